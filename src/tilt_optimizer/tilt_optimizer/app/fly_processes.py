"""``tiltrotor fly SCENARIO --processes``: the loop flown by its ROS 2 nodes as processes.

    tiltrotor fly conversion --processes [--realtime] [--rate HZ] --controller network|true|random --json

Starts ``surrogate_node`` (namespace ``NS/surrogate``, the network file), ``ndi_controller``
(``NS``, ``surrogate:=service``) and ``sim_node`` (``NS``; the scenario's first waypoint as
its trim) as three processes, with the process handling of ``tiltrotor launch``
(app/procs.py: a process group per node, parent-death signal, SIGINT -> SIGTERM -> SIGKILL;
SIGTERM / SIGHUP to the launcher stop every node). ``--controller true`` needs no
surrogate: the controller runs the true model's inverse in its own process (two processes).

``sim_node`` runs in ``lockstep`` (a step as soon as the answer to the last state is in:
faster than real time and deterministic; the numbers equal the in-process ``tiltrotor fly``
bit for bit) or, with ``--realtime``, ``realtime`` (a wall-clock timer; a late answer is a
deadline miss). The launcher waits for the nodes' reports (``report_file`` JSON, written at
``sim/done``), records ``sim/state`` and ``sim/command`` from its own subscriber, and stops
the nodes. The references (the other two controllers) are flown in-process, as the
in-process ``fly`` flies them, unless ``--only``.

:func:`loop_parameters` is the one table of node parameters; ``loop.launch.py`` uses it too.
"""
from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from tilt_msgs_py.ros_setup import LOOP_EXECUTOR

from .procs import (Processes, check_namespace, default_namespace, install_stop_signals, log, node_command,
                    restore_signals, ros_env)

__all__ = ["loop_parameters", "fly_processes", "parameter_args"]

INVERSES = {"network": "network", "true": "true", "random": "random"}


def loop_parameters(scenario, *, scenario_ref: str, namespace: str = "/loop", mode: str = "lockstep",
                    inverse: str = "network", surrogate: str = "service", network_file: str = "",
                    embed_surrogate: bool = False, command_delay_steps: int = 0, steps: int = 0,
                    reliability: str = "reliable", integrator: str = "rk4-loads-held", report_dir: str = "",
                    exit_when_done: bool = False) -> dict:
    """Which nodes to start and their parameters: ``{"namespace", "surrogate_namespace",
    "surrogate": {...} or None, "controller": {...}, "sim": {...}}``.

    ``scenario``: the loaded scenario (its rate is the loop's); ``scenario_ref``: its name or
    file as the controller node resolves it. ``steps`` 0 = the scenario's. The true-model
    inverse runs in the controller's process (no surrogate node). ``report_dir``: the nodes
    write ``sim.json`` and ``controller.json`` there ('' = no files)."""
    if mode not in ("lockstep", "realtime"):
        raise ValueError(f"mode must be 'lockstep' or 'realtime', got {mode!r}")
    if inverse not in INVERSES:
        raise ValueError(f"inverse must be network, random or true, got {inverse!r}")
    if surrogate not in ("service", "inprocess"):
        raise ValueError(f"surrogate must be 'service' or 'inprocess', got {surrogate!r}")
    if int(command_delay_steps) not in (0, 1, 2):
        raise ValueError(f"command_delay_steps must be 0, 1 or 2, got {command_delay_steps!r}")
    if int(steps) < 0:
        raise ValueError(f"steps must be 0 (the scenario's) or more, got {steps!r}")
    ns = check_namespace(namespace)
    if inverse == "true":
        surrogate, embed_surrogate = "inprocess", False
    elif not network_file:
        raise ValueError(f"network_file is needed for the {inverse} inverse")
    sur_ns = f"{ns}/surrogate"
    rep = Path(report_dir) if report_dir else None
    rate = float(scenario.rate_hz)
    ctl = {"scenario": str(scenario_ref), "rate_hz": rate, "inverse": inverse, "surrogate": surrogate,
           "network_file": str(network_file), "surrogate_namespace": sur_ns,
           "report_file": str(rep / "controller.json") if rep else "", "reliability": reliability,
           "embed_surrogate": bool(embed_surrogate), "command_delay_steps": int(command_delay_steps)}
    sim = {"rate_hz": rate, "mode": mode, "airspeed_mps": float(scenario.waypoints[0, 1]),
           "nacelle_deg": float(scenario.waypoints[0, 2]), "height_m": float(scenario.height_m),
           "steps": int(steps) or int(scenario.n_steps), "integrator": integrator,
           "report_file": str(rep / "sim.json") if rep else "", "exit_when_done": bool(exit_when_done),
           "reliability": reliability, "command_delay_steps": int(command_delay_steps)}
    node = {"network_file": str(network_file)} if surrogate == "service" and not embed_surrogate else None
    return {"namespace": ns, "surrogate_namespace": sur_ns, "surrogate": node, "controller": ctl, "sim": sim}


def parameter_args(params: dict) -> list[str]:
    """``-p name:=value`` for a ROS command line; strings are quoted (``inverse:='true'``
    must stay a string), booleans are ``true`` / ``false``."""
    out = []
    for k, v in params.items():
        text = ("true" if v else "false") if isinstance(v, bool) else json.dumps(v)
        out += ["-p", f"{k}:={text}"]
    return out


class _Recorder:
    """The launcher's own subscriber of ``sim/state`` and ``sim/command`` (keep all, reliable)."""

    def __init__(self, ctx, ns: str):
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        self.node = Node("fly_recorder", namespace=ns, context=ctx)
        self.qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        self.states, self.commands = {}, {}
        self.subscribed = False

    def controller_listens(self) -> bool:
        return self.node.count_subscribers(f"{self.node.get_namespace()}/sim/state") > 0

    def subscribe(self):
        from std_msgs.msg import Float64MultiArray

        self.node.create_subscription(Float64MultiArray, "sim/state",
                                      lambda m: self.states.setdefault(int(m.data[0]), np.array(m.data)), self.qos)
        self.node.create_subscription(Float64MultiArray, "sim/command",
                                      lambda m: self.commands.setdefault(int(m.data[0]), np.array(m.data)), self.qos)
        self.subscribed = True

    def history(self, steps: int):
        """(t, states, commands) of the states 0..steps that arrived (in step order; the
        commands of those steps, NaN where one did not arrive), or None when none did."""
        ks = sorted(k for k in self.states if 0 <= k <= steps)
        if not ks:
            return None
        S = np.array([self.states[k] for k in ks])
        C = np.array([self.commands.get(k, np.full(10, np.nan)) for k in ks if k < steps])
        return S[:, 1], S[:, 2:15], C


def _wait_json(path: Path, procs: Processes, deadline: float, what: str) -> dict:
    while True:
        if path.exists() and path.stat().st_size > 0:
            try:
                return json.loads(path.read_text())
            except ValueError:
                pass  # still being written
        procs.check_alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} report ({path}) before the timeout")
        time.sleep(0.05)


def fly_processes(scenario, controller: str, *, scenario_ref: str, network_file: str, out: Path,
                  realtime: bool = False, namespace: str | None = None, delay_steps: int = 0,
                  timeout_s: float | None = None, record: bool = True, quiet: bool = False,
                  executor: str = LOOP_EXECUTOR, embed_surrogate: bool = False) -> dict:
    """Fly ``scenario`` with the three loop nodes as processes, each spinning ``executor``
    ("events": rclpy.experimental.EventsExecutor, the default, measured in bench/bench_loop.py;
    "single": SingleThreadedExecutor); ``embed_surrogate``: the surrogate node in the
    controller's process, on its executor (two processes: the tightest loop over ROS, see
    docs/loop.md); returns ``{"sim", "controller",
    "launch", "history"}`` (``history``: (t, states, commands) as the launcher's subscriber
    got them, or None). The subscriber is passive (the sim does not wait for it) and the
    loop's writers keep only the newest sample, so under load it can miss states:
    ``launch.recorded_states`` counts what it got."""
    old = install_stop_signals()
    try:
        return _fly(scenario, controller, scenario_ref=scenario_ref, network_file=network_file, out=out,
                    realtime=realtime, namespace=namespace, delay_steps=delay_steps, timeout_s=timeout_s,
                    record=record, quiet=quiet, executor=executor, embed_surrogate=embed_surrogate)
    finally:
        restore_signals(old)


def _fly(scenario, controller, *, scenario_ref, network_file, out, realtime, namespace, delay_steps, timeout_s,
         record, quiet, executor, embed_surrogate) -> dict:
    from tilt_msgs_py.ros_setup import executor_kind, localhost_default

    env = ros_env()
    env["TILT_ROS_EXECUTOR"] = executor_kind(executor)  # the nodes' (ros_setup.make_executor)
    localhost_default()  # (ros_env did it already; DDS stays on this host before rclpy.init)
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ns = check_namespace(namespace) if namespace else default_namespace()
    rep_dir = (out / "nodes").resolve()
    rep_dir.mkdir(parents=True, exist_ok=True)
    for f in ("sim.json", "controller.json"):
        (rep_dir / f).unlink(missing_ok=True)
    lp = loop_parameters(scenario, scenario_ref=scenario_ref, namespace=ns,
                         mode="realtime" if realtime else "lockstep", inverse=INVERSES[controller],
                         network_file=network_file if controller != "true" else "", command_delay_steps=delay_steps,
                         report_dir=str(rep_dir), embed_surrogate=embed_surrogate)
    steps = lp["sim"]["steps"]
    timeout = timeout_s if timeout_s is not None else 120.0 + (3.0 if realtime else 2.0) * steps / scenario.rate_hz
    t0 = time.perf_counter()
    ctx = Context()
    rclpy.init(context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    procs = Processes(out.resolve() / "logs", quiet)
    rec = None
    stop = threading.Event()
    spin = None
    started = []
    try:
        rec = _Recorder(ctx, ns) if record else None
        if rec is not None:
            ex.add_node(rec.node)
            spin = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)],
                                    daemon=True)
            spin.start()
        if lp["surrogate"] is not None:
            procs.start("surrogate_node", node_command("tilt_surrogate", "surrogate_node", [
                "-r", f"__ns:={lp['surrogate_namespace']}", *parameter_args(lp["surrogate"])]), env)
            started.append("surrogate_node")
        procs.start("ndi_controller", node_command("tilt_surrogate", "ndi_controller", [
            "-r", f"__ns:={ns}", *parameter_args(lp["controller"])]), env)
        started.append("ndi_controller")
        deadline = time.monotonic() + 90.0
        if rec is not None:
            # the sim starts once sim/state has a reader: the recorder subscribes only after
            # the controller does (it waits for the surrogate), and the sim is started last
            while not rec.controller_listens():
                procs.check_alive()
                if time.monotonic() > deadline:
                    raise TimeoutError("the controller did not subscribe to sim/state within 90 s")
                time.sleep(0.05)
            rec.subscribe()
            lp["sim"]["state_readers"] = 2  # the sim starts once the controller and this recorder are matched
        procs.start("sim_node", node_command("tilt_model", "sim_node", [
            "-r", f"__ns:={ns}", *parameter_args(lp["sim"])]), env)
        started.append("sim_node")
        log(f"{', '.join(started)} started in {ns}; flying {scenario.name} ({steps} steps, "
            f"{lp['sim']['mode']}) ...", quiet)
        end = time.monotonic() + timeout
        sim = _wait_json(rep_dir / "sim.json", procs, end, "sim_node")
        ctl = _wait_json(rep_dir / "controller.json", procs, time.monotonic() + 30.0, "ndi_controller")
        history = None
        if rec is not None:
            end = time.monotonic() + 5.0  # the last messages may still be on their way
            while len(rec.states) < sim["steps"] + 1 and time.monotonic() < end:
                time.sleep(0.05)
            history = rec.history(sim["steps"])
        flight_wall = time.perf_counter() - t0
    finally:
        stop.set()
        if spin is not None:
            spin.join(timeout=2.0)
        codes = procs.stop()
        log(f"stopped: {codes}", quiet)
        ex.shutdown(timeout_sec=1.0)
        if rec is not None:
            rec.node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    launch = {"mode": "processes", "namespace": ns, "nodes": started, "sim_mode": lp["sim"]["mode"],
              "embed_surrogate": bool(lp["controller"]["embed_surrogate"]),
              "ros_domain_id": env.get("ROS_DOMAIN_ID"), "discovery_range": env.get("ROS_AUTOMATIC_DISCOVERY_RANGE"),
              "exit_codes": codes, "parameters": {k: lp[k] for k in ("surrogate", "controller", "sim")},
              "node_reports": {"sim": str(rep_dir / "sim.json"), "controller": str(rep_dir / "controller.json")},
              "logs": str(procs.log_dir), "total_wall_s": flight_wall,
              "recorded_states": len(rec.states) if rec is not None else 0}
    return {"sim": sim, "controller": ctl, "launch": launch, "history": history}


def history_result(history, label: str, steps: int):
    """What ``ndi.conversion_check`` reads, from the recorded history (``steps``: the sim's;
    where the subscriber missed states the check is over the states it got)."""
    t, S, _ = history
    return SimpleNamespace(label=label, t_s=t, states=S, completed_steps=int(steps))
