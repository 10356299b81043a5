# Passed with -DCMAKE_PROJECT_INCLUDE=<this file> when building an interface package
# against the ROS 2 Jazzy PyPI wheels (scripts/setup_ros.sh does that).
#
# Some exported CMake files of the wheels (share/<pkg>/cmake/
# export_<pkg>__rosidl_generator_pyExport.cmake) carry the wheel builder's include
# directories (/opt/python/cpXY-cpXY/include/pythonX.Y and its numpy include) literally in
# their imported targets' INTERFACE_INCLUDE_DIRECTORIES. Those paths do not exist here and
# make the generated targets fail to configure. Cache variables cannot override them, so,
# deferred to the end of configure, drop every entry that starts with /opt/python/ from
# every imported target; rosidl_generator_py adds the real Python and numpy include dirs
# itself. Harmless on a normal ROS install (no such entries).

function(_tilt_strip_wheel_includes_in_dir dir)
  get_property(_targets DIRECTORY "${dir}" PROPERTY IMPORTED_TARGETS)
  foreach(_t IN LISTS _targets)
    get_target_property(_inc ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(_inc)
      set(_kept "")
      set(_dropped FALSE)
      foreach(_d IN LISTS _inc)
        if(_d MATCHES "^/opt/python/")
          set(_dropped TRUE)
        else()
          list(APPEND _kept "${_d}")
        endif()
      endforeach()
      if(_dropped)
        set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
      endif()
    endif()
  endforeach()
  get_property(_subdirs DIRECTORY "${dir}" PROPERTY SUBDIRECTORIES)
  foreach(_s IN LISTS _subdirs)
    _tilt_strip_wheel_includes_in_dir("${_s}")
  endforeach()
endfunction()

function(_tilt_strip_wheel_includes)
  _tilt_strip_wheel_includes_in_dir("${CMAKE_SOURCE_DIR}")
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _tilt_strip_wheel_includes)
