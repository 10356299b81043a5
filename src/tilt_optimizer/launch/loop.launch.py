"""launch_ros launch file for ROS 2 installations: the in-loop nodes (issue 12).

    ros2 launch tilt_optimizer loop.launch.py network_file:=PATH [scenario:=conversion] [rate_hz:=0]
        [mode:=lockstep] [inverse:=network] [surrogate:=service] [embed_surrogate:=false]
        [command_delay_steps:=0] [steps:=0] [reliability:=reliable] [integrator:=rk4-loads-held]
        [report_dir:=DIR] [exit_when_done:=false] [namespace:=/loop] [executor:=events]

``ros2 launch tilt_optimizer loop.launch.py --show-args`` lists every argument (ARGUMENTS
below). Starts ``surrogate_node`` (in ``NAMESPACE/surrogate``, serving ``network_file``),
``ndi_controller`` (``NAMESPACE``) and ``sim_node`` (``NAMESPACE``, trimmed at the
scenario's first waypoint, ``steps`` of the scenario unless given). ``inverse:=true`` runs
the true model's inverse in the controller (no surrogate node); ``embed_surrogate:=true``
runs the surrogate inside the controller's process (one executor); ``surrogate:=inprocess``
calls the inverse in the controller without a node. The flight ends with ``sim/done`` (a
JSON summary, transient local) and, with ``report_dir``, ``sim.json`` and
``controller.json`` there. `tiltrotor fly SCENARIO --processes` starts the same nodes with
the same parameters (tilt_optimizer.app.fly_processes.loop_parameters) without launch_ros.
DDS is kept on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless the
environment chose a range.

The helpers above ``generate_launch_description`` use no launch module, so the tests read
the arguments without launch_ros installed.
"""

#: (name, default, description) of every launch argument
ARGUMENTS = (
    ("scenario", "conversion", "scenario name (shipped with tilt_surrogate) or YAML file"),
    ("rate_hz", "0", "control and simulation rate in Hz (0 = the scenario's)"),
    ("mode", "lockstep", "sim_node mode: lockstep (a step when the answer is in: faster than real time, "
                         "deterministic) or realtime (a wall-clock timer; late answers are deadline misses)"),
    ("inverse", "network", "the controller's inverse: network, random (a network file) or true (the true model)"),
    ("surrogate", "service", "service (the surrogate node's solve_inverse) or inprocess (the inverse in the "
                             "controller's process, no surrogate node)"),
    ("network_file", "", "RBF loop network file (tiltrotor fly writes network.json / network_random.json)"),
    ("embed_surrogate", "false", "run the surrogate node inside the controller's process, one executor"),
    ("command_delay_steps", "0", "0: the answer to state k is applied over step k -> k+1; 1: over k+1 -> k+2"),
    ("steps", "0", "steps to fly (0 = the scenario's whole length)"),
    ("reliability", "reliable", "QoS reliability of sim/state and sim/command: reliable or best_effort"),
    ("integrator", "rk4-loads-held", "sim_node integrator: rk4-loads-held or rk4"),
    ("report_dir", "", "folder the nodes write sim.json and controller.json in at the end ('' = none)"),
    ("exit_when_done", "false", "the sim process exits after its last step"),
    ("namespace", "/loop", "namespace of the loop's nodes (the surrogate in NAMESPACE/surrogate)"),
    ("executor", "events", "the nodes' rclpy executor: events (rclpy.experimental.EventsExecutor) or single "
                           "(SingleThreadedExecutor); set as TILT_ROS_EXECUTOR"),
)


def _bool(name: str, text: str) -> bool:
    t = str(text).strip().lower()
    if t not in ("true", "false", "1", "0"):
        raise ValueError(f"{name} must be true or false, got {text!r}")
    return t in ("true", "1")


def _number(name: str, text: str, kind):
    try:
        return kind(str(text).strip())
    except ValueError:
        raise ValueError(f"{name} must be {'an integer' if kind is int else 'a number'}, got {text!r}") from None


def node_settings(values: dict) -> dict:
    """What the nodes get from the argument values (strings): ``{"namespace",
    "surrogate_namespace", "surrogate": params or None, "controller": params, "sim": params}``."""
    from tilt_surrogate.scenario import load_scenario, scenario_path

    from tilt_optimizer.app.fly_processes import loop_parameters

    from tilt_msgs_py.ros_setup import EXECUTORS

    if values["executor"].strip().lower() not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {values['executor']!r}")
    path = scenario_path(values["scenario"])
    sc = load_scenario(path)
    rate = _number("rate_hz", values["rate_hz"], float)
    if rate < 0:
        raise ValueError(f"rate_hz must be 0 (the scenario's) or positive, got {values['rate_hz']!r}")
    if rate > 0:
        sc = sc.with_rate(rate)
    return loop_parameters(
        sc, scenario_ref=str(path.resolve()), namespace=values["namespace"], mode=values["mode"].strip(),
        inverse=values["inverse"].strip(), surrogate=values["surrogate"].strip(), network_file=values["network_file"],
        embed_surrogate=_bool("embed_surrogate", values["embed_surrogate"]),
        command_delay_steps=_number("command_delay_steps", values["command_delay_steps"], int),
        steps=_number("steps", values["steps"], int), reliability=values["reliability"].strip(),
        integrator=values["integrator"].strip(), report_dir=values["report_dir"],
        exit_when_done=_bool("exit_when_done", values["exit_when_done"]))


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node
    from launch_ros.parameter_descriptions import ParameterValue
    from tilt_msgs_py.ros_setup import localhost_default

    def typed(params: dict) -> dict:  # strings stay strings ('true' is an inverse, not a bool)
        return {k: ParameterValue(v, value_type=str) if isinstance(v, str) else v for k, v in params.items()}

    def nodes(context):
        values = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
        s = node_settings(values)
        actions = []
        if s["surrogate"] is not None:
            actions.append(Node(package="tilt_surrogate", executable="surrogate_node", name="surrogate_node",
                                namespace=s["surrogate_namespace"], output="screen",
                                parameters=[typed(s["surrogate"])]))
        actions.append(Node(package="tilt_surrogate", executable="ndi_controller", name="ndi_controller",
                            namespace=s["namespace"], output="screen", parameters=[typed(s["controller"])]))
        actions.append(Node(package="tilt_model", executable="sim_node", name="sim_node", namespace=s["namespace"],
                            output="screen", parameters=[typed(s["sim"])]))
        return actions

    return LaunchDescription([
        *[DeclareLaunchArgument(name, default_value=default, description=desc) for name, default, desc in ARGUMENTS],
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", localhost_default()),
        SetEnvironmentVariable("TILT_ROS_EXECUTOR", LaunchConfiguration("executor")),
        OpaqueFunction(function=nodes),
    ])
