"""``tiltrotor fly SCENARIO``: fly a scenario in the loop (XV-15 simulator + NDI controller).

    tiltrotor fly conversion --controller network|true|random [--realtime] [--rate HZ]
                             [--out DIR] [--force] [--seed N] [--json] [--only]
                             [--processes [--embed-surrogate] [--namespace NS] [--timeout S]]

SCENARIO is a name from tilt_surrogate/scenarios/ (``conversion``) or a YAML file.
The controller flown is ``--controller``'s; unless ``--only`` the other two are flown
as references too (as fast as possible), so the report always has
``rms_tracking_error.{network,true_inverse,random_network}.{p,q,r}``. The networks are
trained first (seconds) on the true model around the scenario's corridor trims
(``tilt_surrogate.ndi.train_loop_network``: the corridor pattern, and the random pattern of
the same size), unless ``--network`` / ``--random-network`` files are given.

Files in ``--out`` (default ``runs/fly-SCENARIO``): ``record.mcap`` (every step of every
controller flown: ``/fly/<label>/state`` = [t, 13 sim states], ``/fly/<label>/command`` =
[t, p/q/r commands, 8 surfaces, nacelle command, 3 pilot inputs, collective], as
std_msgs/Float64MultiArray with the sim time as log time, via tilt_msgs_py's RecordWriter),
``timehistory_<label>.png`` (commands against responses per axis, nacelle angle, airspeed
and corridor, control saturation), ``network.json``, ``network_random.json`` and
``report.json`` (what ``--json`` prints).

``--processes``: the flown controller goes through sim_node, ndi_controller and
surrogate_node as processes (app/fly_processes.py; lockstep, bit for bit the in-process
numbers, unless ``--realtime``), the references in-process; the report adds ``launch``.
``--embed-surrogate`` puts the surrogate node in the controller's process (two processes).

The core is ROS-free (tilt_surrogate.ndi.run_loop, tilt_model.sim.XV15Sim); the ROS nodes
(sim_node, ndi_controller) run the same core.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from tilt_msgs_py.ros_setup import EXECUTORS, LOOP_EXECUTOR
from tilt_model.cli import ValueParser
from tilt_surrogate.scenario import SCENARIO_DIR, scenario_path  # noqa: F401  (re-exported)

__all__ = ["add_parser", "main", "fly", "scenario_path", "SCENARIO_DIR", "LABELS"]

LABELS = {"network": "network", "true": "true_inverse", "random": "random_network"}
RMS_FACTOR, RMS_MARGIN = 1.2, 0.01  # network RMS <= 1.2 x true-inverse RMS + 0.01 rad/s (issue 12)


def _training_points(scenario, every_s: float = 4.0):
    """(airspeed, nacelle) along the schedule every ``every_s``, near-duplicates dropped."""
    pts = []
    for t in np.arange(0.0, scenario.t_end_s + 1e-9, every_s):
        p = (round(float(scenario.airspeed_cmd(t)), 3), round(float(scenario.nacelle_cmd(t)), 3))
        if not any(abs(p[0] - q[0]) < 2.0 and abs(p[1] - q[1]) < 2.0 for q in pts):
            pts.append(p)
    return pts


def _given_networks(args) -> dict:
    """The networks named by --network / --random-network, loaded and checked before any
    work is done or any file written."""
    from tilt_surrogate import ndi
    from tilt_surrogate.rbf import RBFNetwork

    nets = {}
    for key, path_arg, option in (("network", args.network, "--network"),
                                  ("random", args.random_network, "--random-network")):
        if path_arg:
            nets[key] = RBFNetwork.load(path_arg)
            ndi.check_loop_network(nets[key], f"{option} {path_arg}")
    return nets


def _networks(scenario, args, out: Path, say, given: dict):
    from tilt_surrogate import ndi

    nets = {}
    trims = None
    for key, pattern, fname in (("network", "corridor", "network.json"),
                                ("random", "random", "network_random.json")):
        if key in given:
            nets[key] = given[key]
        else:
            if trims is None:
                say("trimming the model along the corridor ...")
                trims = ndi.corridor_trims(_training_points(scenario))
            say(f"training the {pattern}-pattern network ({args.samples} samples, seed {args.seed}) ...")
            nets[key] = ndi.train_loop_network(trims, n_samples=args.samples, pattern=pattern, seed=args.seed)
        nets[key].save(out / fname)
    return nets


def _plot(path: Path, res, scenario, label: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = res.completed_steps
    t = res.t_s[:n]
    S = res.states[:n]
    fig, ax = plt.subplots(6, 1, figsize=(9, 13), sharex=True)
    rms = res.rms_tracking_error()
    for i, a in enumerate("pqr"):
        ax[i].plot(t, res.rate_cmd[:n, i], "k--", lw=1, label=f"{a} command")
        ax[i].plot(t, S[:, i], "tab:blue", lw=1, label=f"{a} response")
        ax[i].set_ylabel(f"{a} [rad/s]")
        ax[i].legend(loc="upper right", fontsize=7)
        ax[i].set_title(f"RMS tracking error {rms[a]:.4f} rad/s", fontsize=8, loc="left")
    ax[3].plot(t, res.nacelle_cmd_deg[:n], "k--", lw=1, label="command")
    ax[3].plot(t, S[:, 12], "tab:green", lw=1, label="nacelle angle")
    ax[3].set_ylabel("delta_IS [deg]")
    ax[3].legend(loc="upper right", fontsize=7)
    V = np.sqrt(np.sum(S[:, 6:9] ** 2, axis=1))
    vmin, vmax = scenario.corridor_limits(S[:, 12])
    ax[4].fill_between(t, vmin, np.minimum(vmax, V.max() + 20), color="0.9", label="corridor")
    ax[4].plot(t, res.airspeed_cmd_mps[:n], "k--", lw=1, label="command")
    ax[4].plot(t, V, "tab:red", lw=1, label="airspeed")
    ax[4].set_ylabel("airspeed [m/s]")
    ax[4].legend(loc="upper right", fontsize=7)
    for i, nm in enumerate(("s_lat", "s_lon", "s_ped")):
        ax[5].plot(t, res.pilot[:n, i], lw=1, label=nm)
    ax[5].plot(t, res.collective_deg[:n] / 55.0, lw=1, label="collective / 55 deg")
    sat = res.pilot_saturated[:n].any(axis=1) | res.saturated[:n].any(axis=1)
    if sat.any():
        ax[5].fill_between(t, -1.05, 1.05, where=sat, color="tab:red", alpha=0.2, label="saturated")
    ax[5].set_ylim(-1.1, 1.1)
    ax[5].set_ylabel("controls [-]")
    ax[5].legend(loc="upper right", fontsize=7, ncol=3)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(f"XV-15 {scenario.name}, NDI on the {label.replace('_', ' ')}, {scenario.rate_hz:g} Hz")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _array_msg(row) -> dict:
    row = np.asarray(row, dtype=float)
    return {"layout": {"dim": [{"label": "values", "size": int(row.size), "stride": int(row.size)}], "data_offset": 0},
            "data": row}


def _stamp(ns: int) -> dict:
    return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": ""}


def _record(path: Path, results: dict, config: dict | None = None, report: dict | None = None,
            extra=()) -> int:
    """Every step of every controller as Float64MultiArray; the sim time is the log time
    (1 s offset: MCAP log times are positive), the controllers interleaved in time; the
    scenario and settings first (/run_config) and the report last (/run_result), as the
    suite's run records have them. ``extra``: more (topic, row, log time ns) messages,
    written after the controllers' (the ``--processes`` flight as its subscriber saw it)."""
    from tilt_msgs_py.record import RecordWriter

    w = RecordWriter(path)
    try:
        w.write("/run_config", {"header": _stamp(1_000_000_000), "json": json.dumps(config or {})}, 1_000_000_000,
                type_name="tilt_interfaces/msg/RunConfig")
        labels = list(results)
        n = max((r.completed_steps for r in results.values()), default=-1)
        tname = "std_msgs/msg/Float64MultiArray"
        for k in range(n + 1):
            for lab in labels:
                r = results[lab]
                if k > r.completed_steps:
                    continue
                ns = 1_000_000_000 + int(round(r.t_s[k] * 1e9))
                w.write(f"/fly/{lab}/state", _array_msg(np.concatenate([[r.t_s[k]], r.states[k]])), ns, type_name=tname)
                if k < r.completed_steps:
                    cmd = np.concatenate([[r.t_s[k]], r.rate_cmd[k], r.surfaces[k], [r.nacelle_cmd_deg[k]], r.pilot[k],
                                          [r.collective_deg[k]]])
                    w.write(f"/fly/{lab}/command", _array_msg(cmd), ns, type_name=tname)
        end = 1_000_000_000
        for topic, row, ns in extra:
            w.write(topic, _array_msg(row), ns, type_name=tname)
            end = max(end, ns)
        for r in results.values():
            end = max(end, 1_000_000_000 + int(round(r.t_s[r.completed_steps] * 1e9)))
        end += 1
        w.write("/run_result", {"header": _stamp(end), "success": True, "error": "",
                                "run_dir": str(path.parent), "json": json.dumps(report or {})}, end,
                type_name="tilt_interfaces/msg/RunResult")
        return w.count
    finally:
        w.close()


def _inverse(key: str, networks: dict):
    from tilt_surrogate import ndi

    if key == "true":
        return ndi.TrueInverse()
    return ndi.NetworkInverse(networks[key], LABELS[key])


def fly(scenario, controller: str, *, networks: dict, realtime: bool = False, references: bool = True,
        say=lambda s: None) -> tuple[dict, dict]:
    """Fly ``controller`` (and the references); returns (report, {label: LoopResult})."""
    from tilt_surrogate import ndi

    say("trimming the model at the waypoints ...")
    guidance = ndi.Guidance(scenario)
    order = [controller] + ([k for k in ("network", "true", "random") if k != controller] if references else [])
    results = {}
    for key in order:
        lab = LABELS[key]
        say(f"flying {scenario.name} with the NDI on the {lab.replace('_', ' ')}"
            f"{' in real time' if realtime and key == controller else ''} ...")
        results[lab] = ndi.run_loop(guidance, _inverse(key, networks), realtime=realtime and key == controller, label=lab)
    main = results[LABELS[controller]]
    rms = {lab: r.rms_tracking_error() for lab, r in results.items()}
    report = {
        "scenario": scenario.name, "scenario_file": scenario.source, "controller": controller,
        "rate_hz": scenario.rate_hz, "realtime": bool(realtime), "steps": int(main.completed_steps),
        "planned_steps": int(scenario.n_steps), "deadline_misses": int(main.deadline_misses),
        "deadline_miss_fraction": main.deadline_misses / max(1, main.completed_steps),
        "sim_time_s": float(main.completed_steps * scenario.dt_s), "wall_s": float(main.wall_s),
        "realtime_factor": float(main.completed_steps * scenario.dt_s / max(main.wall_s, 1e-9)),
        "faster_than_real_time": bool(main.wall_s < main.completed_steps * scenario.dt_s),
        "rms_tracking_error": rms,
        "conversion": {lab: ndi.conversion_check(r, scenario) for lab, r in results.items()},
        "per_controller": {lab: _per_controller(r) for lab, r in results.items()},
    }
    if "network" in rms and "true_inverse" in rms:
        report["network_within_bound"] = {
            a: bool(rms["network"][a] <= RMS_FACTOR * rms["true_inverse"][a] + RMS_MARGIN) for a in "pqr"}
    return report, results


def _per_controller(r) -> dict:
    n = r.completed_steps
    return {"steps": int(n), "wall_s": float(r.wall_s), "deadline_misses": int(r.deadline_misses),
            "model_failures": int(r.model_failures),
            "inverse_not_converged_steps": int(np.sum(~r.inverse_converged[:n])),
            "pilot_saturated_steps": int(np.sum(r.pilot_saturated[:n].any(1))),
            "inverse_call_us": {"median": float(np.median(r.inverse_s[:n]) * 1e6),
                                "p99": float(np.percentile(r.inverse_s[:n], 99) * 1e6)},
            "step_ms": {"median": float(np.median(r.step_s[:n]) * 1e3),
                        "p99": float(np.percentile(r.step_s[:n], 99) * 1e3)}}


def fly_through_processes(scenario, args, out: Path, nets: dict, say):
    """``--processes``: --controller through the loop nodes as processes (app/fly_processes),
    the references in-process; returns (report, {label: LoopResult} of the references,
    extra record messages)."""
    from tilt_surrogate import ndi

    from .fly_processes import fly_processes, history_result

    key, lab = args.controller, LABELS[args.controller]
    net_file = {"network": out / "network.json", "random": out / "network_random.json"}.get(key, "")
    say(f"flying {scenario.name} with the NDI on the {lab.replace('_', ' ')} through processes "
        f"({'real time' if args.realtime else 'lockstep'}) ...")
    got = fly_processes(scenario, key, scenario_ref=str(scenario_path(args.scenario).resolve()),
                        network_file=str(Path(net_file).resolve()) if net_file else "", out=out,
                        realtime=args.realtime, namespace=args.namespace, timeout_s=args.timeout,
                        quiet=args.quiet, executor=args.executor, embed_surrogate=args.embed_surrogate)
    sim, ctl, hist = got["sim"], got["controller"], got["history"]
    results = {}
    if not args.only:
        guidance = ndi.Guidance(scenario)
        for k in ("network", "true", "random"):
            if k != key:
                say(f"flying the reference: NDI on the {LABELS[k].replace('_', ' ')} (in-process) ...")
                results[LABELS[k]] = ndi.run_loop(guidance, _inverse(k, nets), label=LABELS[k])
    rms = {lab: ctl["rms_tracking_error"], **{k: r.rms_tracking_error() for k, r in results.items()}}
    steps = int(sim["steps"])
    conversion = {lab: ndi.conversion_check(history_result(hist, lab, steps), scenario) if hist is not None
                  else {"complete": None, "why": "the launcher's subscriber got no state"}}
    conversion[lab]["recorded_states"] = got["launch"]["recorded_states"]  # of steps + 1
    conversion.update({k: ndi.conversion_check(r, scenario) for k, r in results.items()})
    wall = float(sim["wall_s"])
    report = {
        "scenario": scenario.name, "scenario_file": scenario.source, "controller": key, "rate_hz": scenario.rate_hz,
        "realtime": bool(args.realtime), "steps": steps, "planned_steps": int(scenario.n_steps),
        "deadline_misses": int(sim["deadline_misses"]), "deadline_miss_fraction": sim["deadline_misses"] / max(1, steps),
        "sim_time_s": float(sim["sim_time_s"]), "wall_s": wall,
        "realtime_factor": float(sim["sim_time_s"] / max(wall, 1e-9)),
        "faster_than_real_time": bool(wall < sim["sim_time_s"]), "rms_tracking_error": rms, "conversion": conversion,
        "per_controller": {lab: {"steps": steps, "wall_s": wall, "deadline_misses": int(sim["deadline_misses"]),
                                 "late_commands": int(sim["late_commands"]),
                                 "inverse_not_converged_steps": int(ctl["inverse_not_converged"]),
                                 "failed_calls": int(ctl["failed_calls"]), "skipped_states": int(ctl["skipped_states"]),
                                 "surrogate_call_ms": ctl["call_ms"], "sim_step_ms": sim["sim_step_ms"],
                                 "final_state": sim["state"]},
                           **{k: _per_controller(r) for k, r in results.items()}},
        "launch": got["launch"],
    }
    if "network" in rms and "true_inverse" in rms:
        report["network_within_bound"] = {
            a: bool(rms["network"][a] <= RMS_FACTOR * rms["true_inverse"][a] + RMS_MARGIN) for a in "pqr"}
    extra = []
    if hist is not None:
        t, S, C = hist
        for k in range(S.shape[0]):
            ns = 1_000_000_000 + int(round(t[k] * 1e9))
            extra.append((f"/fly/{lab}/state", np.concatenate([[t[k]], S[k]]), ns))
            if k < C.shape[0] and np.all(np.isfinite(C[k])):
                extra.append((f"/fly/{lab}/sim_command", np.concatenate([[t[k]], C[k, 1:]]), ns))
    return report, results, extra


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("fly", help="fly a scenario in the loop (XV-15 sim + NDI on a surrogate network)",
                              description=__doc__.split("\n\n")[0])
    _arguments(p)
    p.set_defaults(func=_run)
    return p


def _arguments(p):
    from .common import finite_float, folder_name, positive, seed_type

    p.add_argument("scenario", help="scenario name (a file shipped in tilt_surrogate/scenarios/NAME.yaml) or a YAML file")
    p.add_argument("--controller", choices=("network", "true", "random"), default="network",
                   help="the inverse of the controller flown: surrogate network, true model, random-pattern network")
    p.add_argument("--realtime", action="store_true", help="pace the flown controller's loop to the wall clock")
    p.add_argument("--rate", type=finite_float("--rate", 0), default=None, help="control and simulation rate in Hz "
                   "(default: the scenario's)")
    p.add_argument("--only", action="store_true", help="fly only --controller (no references; the report lacks "
                   "their RMS figures)")
    p.add_argument("--out", type=lambda text: Path(folder_name()(text)), default=None,
                   help="output folder (default runs/fly-SCENARIO)")
    p.add_argument("--force", action="store_true", help="write into an output folder that already holds files")
    p.add_argument("--seed", type=seed_type(), default=0, help="seed of the networks' sample patterns")
    p.add_argument("--samples", type=positive("--samples", 5000, low=10), default=600,
                   help="training samples per network")
    p.add_argument("--network", type=Path, default=None, help="corridor network file (skip training)")
    p.add_argument("--random-network", type=Path, default=None, help="random-pattern network file (skip training)")
    p.add_argument("--no-record", action="store_true", help="no record.mcap")
    p.add_argument("--no-figures", action="store_true", help="no PNGs")
    p.add_argument("--processes", action="store_true", help="fly --controller through sim_node, ndi_controller and "
                   "surrogate_node as processes (lockstep unless --realtime; the references in-process)")
    p.add_argument("--executor", choices=EXECUTORS, default=LOOP_EXECUTOR,
                   help="with --processes: the nodes' rclpy executor: events (rclpy.experimental.EventsExecutor, "
                        "the default: fewer deadline misses in bench/bench_loop.py) or single "
                        "(SingleThreadedExecutor); also TILT_ROS_EXECUTOR for ros2 run")
    p.add_argument("--embed-surrogate", action="store_true",
                   help="with --processes: run the surrogate node inside the controller's process, on its "
                        "executor (two processes instead of three: the tightest loop over ROS; docs/loop.md)")
    p.add_argument("--namespace", default=None, help="with --processes: the nodes' ROS namespace "
                   "(default /tilt_<pid>_<n>)")
    p.add_argument("--timeout", type=finite_float("--timeout", 0), default=None, help="with --processes: seconds to wait for "
                   "the flight (default 120 + 2 s per simulated second, 3 in real time)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _run(args) -> int:
    from tilt_surrogate.scenario import load_scenario

    say = (lambda s: None) if args.quiet else (lambda s: sys.stderr.write(s + "\n"))
    scenario = load_scenario(scenario_path(args.scenario))
    if args.rate is not None:
        scenario = scenario.with_rate(args.rate)
    out = args.out or Path("runs") / f"fly-{scenario.name}"
    if args.namespace and not args.processes:
        raise ValueError("--namespace needs --processes")
    if args.embed_surrogate and not args.processes:
        raise ValueError("--embed-surrogate needs --processes")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise ValueError(f"--out {out} already holds files; use --force to overwrite them")
    given = _given_networks(args)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    nets = _networks(scenario, args, out, say, given)
    extra = ()
    if args.processes:
        from .common import native_stdout_to_stderr

        with native_stdout_to_stderr():  # DDS messages never mix into the report on stdout
            report, results, extra = fly_through_processes(scenario, args, out, nets, say)
    else:
        report, results = fly(scenario, args.controller, networks=nets, realtime=args.realtime,
                              references=not args.only, say=say)
    files = {"network": str(out / "network.json"), "random_network": str(out / "network_random.json")}
    if not args.no_figures:
        for lab, r in results.items():
            f = out / f"timehistory_{lab}.png"
            _plot(f, r, scenario, lab)
            files[f"timehistory_{lab}"] = str(f)
    if not args.no_record:
        say("recording ...")
        config = {"command": "fly", "scenario": scenario.to_dict(), "controller": args.controller,
                  "realtime": bool(args.realtime), "seed": args.seed, "samples": args.samples,
                  "networks": {k: v.get_params() for k, v in nets.items()}}
        if args.processes:
            config["processes"] = report["launch"]["parameters"]
        n = _record(out / "record.mcap", results, config, report, extra)
        files["record"] = str(out / "record.mcap")
        report["record_messages"] = n
    report["files"] = files
    report["total_wall_s"] = time.perf_counter() - t0
    tmp = out / "report.json.tmp"
    tmp.write_text(json.dumps(report, indent=1))
    tmp.replace(out / "report.json")
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(summary(report))
    return 0


def summary(report: dict) -> str:
    L = [f"{report['scenario']}: controller {report['controller']}, {report['rate_hz']:g} Hz, {report['steps']} steps, "
         f"{report['sim_time_s']:.1f} s simulated in {report['wall_s']:.1f} s "
         f"({report['realtime_factor']:.2f}x real time), deadline misses {report['deadline_misses']}"]
    L.append("RMS tracking error [rad/s]      p        q        r")
    for lab, r in report["rms_tracking_error"].items():
        c = report["conversion"][lab]
        L.append(f"  {lab:<22} {r['p']:8.4f} {r['q']:8.4f} {r['r']:8.4f}   conversion "
                 f"{'complete' if c['complete'] else 'NOT complete'} (corridor margin {c['min_corridor_margin_mps']:.1f} m/s)")
    if "network_within_bound" in report:
        ok = report["network_within_bound"]
        L.append(f"network <= {RMS_FACTOR} x true + {RMS_MARGIN}: " + ", ".join(f"{a} {'yes' if ok[a] else 'NO'}" for a in "pqr"))
    return "\n".join(L)


def main(argv=None) -> int:
    ap = ValueParser(prog="tiltrotor fly", description=__doc__.split("\n\n")[0])
    _arguments(ap)
    args = ap.parse_args(argv)
    try:
        return _run(args)
    except (ValueError, OSError) as exc:
        sys.stderr.write(f"tiltrotor fly: error: {exc}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
