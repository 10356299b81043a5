"""Benchmark: the in-loop controller over ROS 2 at a control rate, in several process layouts.

    unshare -n bash -c 'ip link set lo up; .venv/bin/python bench/bench_loop.py [--rate 200] [--seconds 20] [--json]'

The conversion scenario's first ``--seconds`` (helicopter mode, doublets, the start of the
conversion) flown in real time at ``--rate`` Hz: ``sim_node`` (mode realtime, a wall-clock
timer), ``ndi_controller`` (incremental NDI, the corridor network) and, where named, the
``surrogate_node`` answering ``solve_inverse``. Layouts:

* ``three``: sim, controller and surrogate as three processes (controller ->
  ``solve_inverse`` service of the surrogate process);
* ``one``: the same three nodes in one process, one SingleThreadedExecutor (the service
  calls stay inside the process);
* ``embedded``: sim in one process; controller + surrogate in another, one executor
  (``embed_surrogate:=true``);
* ``inprocess``: sim in one process; the controller calls tilt_surrogate.inverse directly
  (no surrogate node: the tightest loop);
* ``null``: as ``three``, but the surrogate process is ``bench/null_surrogate.py``, which
  answers at once with the request's initial guess: the call's transport floor (not in
  the default list; that layout's tracking figures mean nothing: the pilot inputs stay at
  their guesses and the aircraft drifts).

``--delay 1`` (default): the command answering state k is applied from step k + 1 on, so
the simulator integrates the next step while the controller (and surrogate) work on the
last state, on the other core; each has a whole period. ``--delay 0``: sim step, transport,
controller and surrogate must fit in one period together.

Reported per layout: steps, deadline misses (a step whose command, the answer to the last
state, had not arrived at the sim's tick) and their fraction, the surrogate call latency
(``solve_inverse`` round trip as the controller sees it; for ``inprocess`` the whole
controller step), median / p99, and the RMS rate-tracking error. Targets (issue 12):
misses < 0.5 % of steps and surrogate call p99 <= 1 ms for ``three`` on 2 cores.

DDS stays on this host; the nodes are started and stopped by tilt_optimizer.app.procs (the
launchers' helper: a process group each, parent-death signal, SIGINT -> SIGTERM -> SIGKILL;
SIGTERM / SIGHUP to the bench stop them).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for _pkg in ("tilt_model", "tilt_msgs_py", "tilt_optimizer", "tilt_surrogate"):
    _p = str(REPO / "src" / _pkg)
    if _p not in sys.path:
        sys.path.append(_p)

LAYOUTS = ("three", "one", "embedded", "inprocess", "null")
TARGET_MISS_FRACTION = 0.005
TARGET_CALL_P99_MS = 1.0


def _start(procs, pkg: str, exe: str, params: dict, ns: str, name: str):
    """One node as a process (tilt_optimizer.app.procs: the launchers' helper: own process
    group, parent-death signal, output in the layout's log folder)."""
    from tilt_optimizer.app.fly_processes import parameter_args
    from tilt_optimizer.app.procs import node_command, ros_env

    return procs.start(name, node_command(pkg, exe, ["-r", f"__ns:={ns}", *parameter_args(params)]), ros_env())


def _sim_params(args, report: Path, sc) -> dict:
    v, nac = float(sc.waypoints[0, 1]), float(sc.waypoints[0, 2])
    return {"rate_hz": float(args.rate), "mode": "realtime", "airspeed_mps": v, "nacelle_deg": nac,
            "height_m": float(sc.height_m), "steps": int(round(args.seconds * args.rate)), "report_file": str(report),
            "reliability": args.reliability, "command_delay_steps": int(args.delay)}


def _ctl_params(args, net: Path, report: Path, surrogate: str, ns: str, embed: bool = False) -> dict:
    return {"scenario": "conversion", "rate_hz": float(args.rate), "network_file": str(net), "surrogate": surrogate,
            "surrogate_namespace": f"{ns}/surrogate", "report_file": str(report), "reliability": args.reliability,
            "embed_surrogate": bool(embed), "command_delay_steps": int(args.delay)}


def _wait_file(path: Path, procs, timeout: float) -> dict:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and path.stat().st_size > 0:
            time.sleep(0.3)
            return json.loads(path.read_text())
        procs.check_alive()
        time.sleep(0.2)
    raise TimeoutError(f"no {path.name} after {timeout} s")


def run_layout(layout: str, args, net: Path, tmp: Path, sc) -> dict:
    from tilt_optimizer.app.procs import Processes

    tmp.mkdir(parents=True, exist_ok=True)
    ns = f"/bl_{layout}_{tmp.name}"
    sim_rep, ctl_rep = tmp / f"{layout}_sim.json", tmp / f"{layout}_ctl.json"
    timeout = args.seconds * 3 + 120
    if layout == "one":
        return run_one_process(args, net, tmp, sc, ns, sim_rep, ctl_rep, timeout)
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}")
    procs = Processes(tmp / layout, quiet=True)
    try:
        if layout == "three":
            _start(procs, "tilt_surrogate", "surrogate_node", {"network_file": str(net)}, f"{ns}/surrogate",
                   "surrogate_node")
        elif layout == "null":
            from tilt_optimizer.app.procs import ros_env

            procs.start("null_surrogate", [sys.executable, str(REPO / "bench" / "null_surrogate.py"), "--ros-args",
                                           "-r", f"__ns:={ns}/surrogate"], ros_env())
        _start(procs, "tilt_surrogate", "ndi_controller",
               _ctl_params(args, net, ctl_rep, "inprocess" if layout == "inprocess" else "service", ns,
                           embed=layout == "embedded"), ns, "ndi_controller")
        _start(procs, "tilt_model", "sim_node", _sim_params(args, sim_rep, sc), ns, "sim_node")
        s = _wait_file(sim_rep, procs, timeout)
        c = _wait_file(ctl_rep, procs, 30.0)
    finally:
        procs.stop()
    return _summary(layout, s, c)


def run_one_process(args, net, tmp, sc, ns, sim_rep, ctl_rep, timeout) -> dict:
    """The three nodes in this process on one executor (TILT_ROS_EXECUTOR's)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from tilt_msgs_py.ros_setup import make_executor

    from tilt_model.sim_node import SimNode
    from tilt_surrogate.ndi_controller import NDIControllerNode
    from tilt_surrogate.surrogate_node import SurrogateNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    nodes = []
    try:
        P = lambda d: [Parameter(k, value=v) for k, v in d.items()]  # noqa: E731
        cp = _ctl_params(args, net, ctl_rep, "service", ns)
        cp.pop("embed_surrogate")
        nodes.append(SurrogateNode(namespace=f"{ns}/surrogate", context=ctx,
                                   parameter_overrides=P({"network_file": str(net)})))
        nodes.append(NDIControllerNode(namespace=ns, context=ctx, parameter_overrides=P(cp)))
        nodes.append(SimNode(namespace=ns, context=ctx, parameter_overrides=P(_sim_params(args, sim_rep, sc))))
        ex = make_executor(context=ctx)
        for n in nodes:
            ex.add_node(n)
        end = time.monotonic() + timeout
        while not (sim_rep.exists() and nodes[1].reported) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        ex.shutdown(timeout_sec=1.0)
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return _summary("one", json.loads(sim_rep.read_text()), json.loads(ctl_rep.read_text()))


def _summary(layout, s, c) -> dict:
    steps = max(1, s["steps"])
    return {"layout": layout, "steps": s["steps"], "wall_s": s["wall_s"], "deadline_misses": s["deadline_misses"],
            "miss_fraction": s["deadline_misses"] / steps, "sim_step_ms": s["sim_step_ms"],
            "surrogate_call_ms": c["call_ms"], "rms_tracking_error": c["rms_tracking_error"],
            "skipped_states": c["skipped_states"], "inverse_not_converged": c["inverse_not_converged"]}


def table(res) -> str:
    L = [f"machine: {res['machine']}", f"rate {res['rate_hz']:g} Hz, {res['seconds']:g} s of the conversion scenario, "
         f"QoS keep-last 1 {res['reliability']}, command delay {res['command_delay_steps']} step(s)", "",
         "| layout | executor | steps | deadline misses | miss % | surrogate call median | p99 | sim step median | RMS p / q / r |",
         "|---|---|---|---|---|---|---|---|---|"]
    names = {"three": "sim, controller, surrogate: 3 processes", "one": "the same 3 nodes in 1 process (1 executor)",
             "embedded": "sim | controller + surrogate (1 executor)", "inprocess": "sim | controller, inverse in-process",
             "null": "3 processes, a surrogate that does no work (floor)"}
    for r in res["layouts"]:
        if "error" in r:
            L.append(f"| {names[r['layout']]} | {r['executor']} | failed: {r['error']} | | | | | | |")
            continue
        c = r["surrogate_call_ms"]
        e = r["rms_tracking_error"]
        L.append(f"| {names[r['layout']]} | {r['executor']} | {r['steps']} | {r['deadline_misses']} | {100 * r['miss_fraction']:.2f} % | "
                 f"{c['median']:.3f} ms | {c['p99']:.3f} ms | {r['sim_step_ms']['median']:.2f} ms | "
                 f"{e['p']:.4f} / {e['q']:.4f} / {e['r']:.4f} |")
    for t in [r for r in res["layouts"] if r["layout"] == "three" and "error" not in r]:
        L.append("")
        L.append(f"targets (3 processes, {t['executor']}): misses < {100 * TARGET_MISS_FRACTION:g} % -- {100 * t['miss_fraction']:.2f} % "
                 f"{'MET' if t['miss_fraction'] < TARGET_MISS_FRACTION else 'NOT MET'}; surrogate call p99 <= "
                 f"{TARGET_CALL_P99_MS:g} ms -- {t['surrogate_call_ms']['p99']:.3f} ms "
                 f"{'MET' if t['surrogate_call_ms']['p99'] <= TARGET_CALL_P99_MS else 'NOT MET'}")
    for t in [r for r in res["layouts"] if r["layout"] == "null" and "error" not in r]:
        L.append("")
        L.append(f"floor ({t['executor']}): the call through a surrogate that does no work, median "
                 f"{t['surrogate_call_ms']['median']:.3f} ms, p99 {t['surrogate_call_ms']['p99']:.3f} ms "
                 f"(its RMS figures mean nothing)")
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=200.0, help="control and simulation rate (Hz)")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per layout (real time)")
    ap.add_argument("--layouts", default="three,one,embedded,inprocess",
                    help="comma-separated layouts: three, one, embedded, inprocess, null (the floor; not by default)")
    ap.add_argument("--reliability", choices=("reliable", "best_effort"), default="reliable")
    ap.add_argument("--delay", type=int, choices=(0, 1), default=1,
                    help="command delay in steps: 1 pipelines the sim step and the controller (default), "
                         "0 needs sim + controller + transport within one period")
    ap.add_argument("--network", type=Path, default=None, help="loop network file (default: train one here)")
    ap.add_argument("--domain", type=int, default=87, help="ROS_DOMAIN_ID")
    ap.add_argument("--executors", default="events,single",
                    help="comma-separated rclpy executors of the nodes, each layout flown with each: events "
                         "(rclpy.experimental.EventsExecutor, the loop's default) and single (SingleThreadedExecutor)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from tilt_msgs_py.ros_setup import EXECUTORS

    layouts = [x.strip() for x in args.layouts.split(",") if x.strip()]
    if not layouts or any(x not in LAYOUTS for x in layouts):
        ap.error(f"--layouts: a comma-separated list of {', '.join(LAYOUTS)}")
    executors = [x.strip() for x in args.executors.split(",") if x.strip()]
    if not executors or any(x not in EXECUTORS for x in executors):
        ap.error(f"--executors: a comma-separated list of {', '.join(EXECUTORS)}")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(args.domain)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    tmp = Path(tempfile.mkdtemp(prefix="bench_loop_"))
    os.environ.setdefault("ROS_LOG_DIR", str(tmp / "ros_log"))
    from tilt_optimizer.app.procs import install_stop_signals

    install_stop_signals()  # SIGTERM / SIGHUP: every layout's finally stops its nodes

    from tilt_optimizer.app.fly import _training_points, scenario_path
    from tilt_surrogate import ndi
    from tilt_surrogate.scenario import load_scenario

    sc = load_scenario(scenario_path("conversion")).with_rate(args.rate)
    net = args.network
    if net is None:
        print("training the loop network ...", file=sys.stderr)
        net = tmp / "network.json"
        ndi.train_loop_network(ndi.corridor_trims(_training_points(sc)), seed=0).save(net)
    res = {"machine": f"{platform.node()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
                      f"{os.environ['RMW_IMPLEMENTATION']}, load average {os.getloadavg()[0]:.2f} at start",
           "rate_hz": args.rate, "seconds": args.seconds, "reliability": args.reliability,
           "command_delay_steps": args.delay, "layouts": []}
    for layout in layouts:
        for executor in executors:
            print(f"layout {layout}, executor {executor} ...", file=sys.stderr)
            os.environ["TILT_ROS_EXECUTOR"] = executor  # the node processes' (ros_setup.make_executor)
            try:
                row = run_layout(layout, args, net, tmp / executor, sc)
            except (RuntimeError, TimeoutError, OSError, ValueError) as exc:  # report it, go on
                row = {"layout": layout, "error": f"{type(exc).__name__}: {exc}"}
            row["executor"] = executor
            res["layouts"].append(row)
    print(json.dumps(res, indent=1) if args.json else table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
