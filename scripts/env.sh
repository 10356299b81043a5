# Environment for running the suite from ./.venv (sourced by run.sh and test.sh).
# DDS stays on this machine unless the caller already chose otherwise.
REPO=${REPO:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)}
VENV=${TILT_VENV:-$REPO/.venv}
export PATH="$VENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_LOG_DIR=${ROS_LOG_DIR:-$REPO/build/ros_log}
export MPLBACKEND=Agg
export PYTHONUNBUFFERED=1
