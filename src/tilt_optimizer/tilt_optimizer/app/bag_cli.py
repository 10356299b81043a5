"""``tiltrotor bag info|compare|replay``: the MCAP run records (tilt_msgs_py.record).

    tiltrotor bag info FILE [--json]
    tiltrotor bag compare A B [--png PATH] [--json]
    tiltrotor bag replay FILE [--network NET] [--via-node] [--json]

FILE may be a run folder (its run.mcap is used) or a rosbag2 folder (its one .mcap file). Records are only read, never written.
Warnings (a record cut short, an unknown schema) go to stderr; errors print one line and
exit with status 2.
"""
from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np

from tilt_msgs_py.jsonutil import dumps

from .common import one_line_error

EXIT_ERROR = 2
#: `bag info` of a damaged record (it still prints what it could read)
EXIT_DAMAGED = 1

__all__ = ["register", "info", "compare", "replay"]


# ----------------------------------------------------------------------------- helpers
def _path(p) -> Path:
    """A record file, or a folder: a run folder's run.mcap, else the one .mcap file of a
    rosbag2 folder (``ros2 bag record -s mcap -o NAME`` writes NAME/NAME_0.mcap beside
    metadata.yaml)."""
    p = Path(p)
    if not p.is_dir():
        return p
    if (p / "run.mcap").exists():
        return p / "run.mcap"
    found = sorted(p.glob("*.mcap"))
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        raise ValueError(f"{p} holds {len(found)} .mcap files ({', '.join(f.name for f in found[:4])}"
                         f"{', ...' if len(found) > 4 else ''}); name one")
    raise ValueError(f"{p} is a folder without run.mcap or any .mcap file: not a run folder or an MCAP "
                     f"rosbag2 folder")


def _read(path):
    from tilt_msgs_py.record import RecordWarning, read_run

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RecordWarning)
        rec = read_run(_path(path))
    for w in caught:
        if issubclass(w.category, RecordWarning):
            sys.stderr.write(f"tiltrotor bag: warning: {w.message}\n")
    return rec


def _case_name(cfg: dict | None):
    if not cfg:
        return None
    c = cfg.get("case")
    return c.get("name") if isinstance(c, dict) else c


def _results(rec) -> dict:
    res = rec.result or {}
    out = {}
    opt = res.get("optimized") or {}
    if opt:
        out["optimized_mse"] = opt.get("mse")
        out["optimized_test_mse"] = opt.get("test_mse")
    for name, b in (res.get("baselines") or {}).items():
        if "mse_mean" in b:
            out[f"{name}_mse_mean"] = b.get("mse_mean")
            out[f"{name}_mse_median"] = b.get("mse_median")
        elif "mse" in b:
            out[f"{name}_mse"] = b.get("mse")
    if "ratio_random_mean_to_optimized" in res:
        out["ratio_random_mean_to_optimized"] = res["ratio_random_mean_to_optimized"]
    tr = res.get("time_response")
    if tr:
        out["time_response_rms_error"] = tr.get("rms_error")
    # a simulation record (tiltrotor simulate): its RMS errors and its networks' grid MSEs
    for key in ("rms_error", "rms_tracking_error", "optimized_mse", "random_mse_mean"):
        if key in res and key not in out:
            out[key] = res[key]
    if not rec.result and rec.progress:
        out["last_elite_mse"] = float(rec.elite_mse[-1])
    return out


def _config_view(cfg: dict | None) -> dict:
    if not cfg:
        return {}
    net = cfg.get("network") or {}
    # an optimizer record from before method/width/polish were recorded ran DPSORK with the
    # rule and no polish; a simulation record (tiltrotor simulate) has no such settings
    sim = cfg.get("simulation")
    return {
        "case": _case_name(cfg),
        **({"simulation": sim} if sim is not None else {}),
        "seed": cfg.get("seed"),
        "samples": cfg.get("samples"),
        "particles": cfg.get("particles"),
        "generations": cfg.get("generations"),
        "rk4_step": cfg.get("rk4_step"),
        "random_draws": cfg.get("random_draws"),
        "method": cfg.get("method", None if sim is not None else "dpsork"),
        "width": cfg.get("width", None if sim is not None else "rule"),
        "polish": cfg.get("polish", None if sim is not None else 0),
        "spread": net.get("spread"),  # the rule's N^(-1/d) (the chosen widths are the network's)
        "max_neurons": net.get("max_neurons"),
        "validation_grid_points": cfg.get("validation_grid_points"),
        "software": cfg.get("software"),
        "resumed": cfg.get("resumed"),
    }


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, dict):
        return ", ".join(f"{k} {_fmt(x)}" for k, x in v.items())
    return str(v)


# ----------------------------------------------------------------------------- info
def info(path) -> dict:
    rec = _read(path)
    return {
        "file": str(_path(path)),
        "complete": rec.complete,
        "damaged": rec.damaged,
        "record_version": rec.record_version,
        "topics": rec.topics,
        "messages": int(sum(t["count"] for t in rec.topics.values())),
        "finished": bool(rec.result),
        "generations_recorded": rec.last_generation,
        "resumable_generation": max(rec.states) if rec.states else 0,
        "config": _config_view(rec.config),
        "results": _results(rec),
        "warnings": rec.warnings,
    }


def cmd_info(args) -> int:
    out = info(args.file)
    # a damaged record (a chunk whose CRC does not match) is reported, and the exit status says so
    status = EXIT_DAMAGED if out.get("damaged") else 0
    if status:
        sys.stderr.write(f"tiltrotor bag info: {out['file']} is damaged in {out['damaged']}\n")
    if args.json:
        print(dumps(out))
        return status
    kind = (f"run record v{out['record_version']}" if out["record_version"] is not None
            else "recording of the suite's ROS topics")
    state = "complete" if out["complete"] else ("DAMAGED" if out.get("damaged") else "INCOMPLETE (cut short)")
    print(f"{out['file']}: {kind}, {state}, {out['messages']} messages")
    print("topics:")
    for t, d in out["topics"].items():
        print(f"  {t:24s} {d['type']:42s} {d['count']:6d}")
    print("configuration:")
    for k, v in out["config"].items():
        if v is not None:
            print(f"  {k:24s} {_fmt(v)}")
    planned = out["config"].get("generations")
    if out["generations_recorded"] or planned:
        resumable = out["resumable_generation"]
        state = ("finished" if out["finished"] else
                 f"resumable from {resumable}" if resumable else "no optimizer state: not resumable")
        print(f"generations recorded: {out['generations_recorded']}" + (f" of {planned}" if planned else "")
              + f" ({state})")
    else:
        print("generations recorded: none (not an optimization run)")
    if out["results"]:
        print("results:")
        for k, v in out["results"].items():
            print(f"  {k:32s} {_fmt(v)}")
    return status


# ----------------------------------------------------------------------------- compare
def _err_map(rec):
    v = rec.validation or {}
    if "grid" not in v or "prediction" not in v:
        return None
    return v["grid"], np.sum((v["prediction"] - v["truth"]) ** 2, axis=1)


def _check_png(png, a, b) -> str:
    """``--png`` of ``bag compare``, checked before any record is read: a name matplotlib
    can write, in a folder that exists, not a folder and not one of the inputs. Returns the
    file name that will be written (``.png`` added where it has none)."""
    from tilt_model.cli import CliError, check_output_file

    inputs = {_path(p).resolve() for p in (a, b) if Path(p).exists()}
    if Path(png).resolve() in inputs:
        raise ValueError(f"--png {png} is one of the inputs; not writing over it")
    try:
        png = check_output_file("--png", png)
    except CliError as exc:  # a usage error, in the bag tools' one-line form
        raise ValueError(str(exc)) from None
    if Path(png).resolve() in inputs:
        raise ValueError(f"--png {png} is one of the inputs; not writing over it")
    return png


def compare(a, b, png=None) -> dict:
    png = _check_png(png, a, b) if png else None  # (--png '' is no figure, as for field and validate)
    ra, rb = _read(a), _read(b)
    ca, cb = _config_view(ra.config), _config_view(rb.config)
    keys = list(dict.fromkeys(list(ca) + list(cb)))
    config = {k: {"a": ca.get(k), "b": cb.get(k), "same": ca.get(k) == cb.get(k)} for k in keys}
    resa, resb = _results(ra), _results(rb)
    rkeys = list(dict.fromkeys(list(resa) + list(resb)))
    results = {k: {"a": resa.get(k), "b": resb.get(k)} for k in rkeys}
    out = {
        "a": str(_path(a)), "b": str(_path(b)),
        "config": config,
        "results": results,
        "elite_mse": {"a": ra.elite_mse, "b": rb.elite_mse},
        "mean_mse": {"a": ra.mean_mse, "b": rb.mean_mse},
        "error_map": None,
        "png": None,
        "damaged": [str(_path(p)) for p, r in ((a, ra), (b, rb)) if r.damaged],  # exit status as bag info
    }
    ea, eb = _err_map(ra), _err_map(rb)
    if ea is not None and eb is not None:
        if ea[0].shape == eb[0].shape and np.array_equal(ea[0], eb[0]):
            diff = ea[1] - eb[1]
            out["error_map"] = {
                "shared_grid": True, "points": int(diff.size),
                "mse_a": float(ea[1].mean()), "mse_b": float(eb[1].mean()),
                "mean_difference": float(diff.mean()), "max_abs_difference": float(np.max(np.abs(diff))),
                "fraction_a_better": float(np.mean(diff < 0)),
            }
        else:
            out["error_map"] = {"shared_grid": False}
    if png is None:  # no --png, no file: `bag compare` only reads (it never writes into the current folder)
        return out
    png = Path(png)
    _plot_compare(png, ra, rb, out, ea, eb)
    out["png"] = str(png)
    return out


def _plot_compare(png: Path, ra, rb, out, ea, eb) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shared = bool(out["error_map"] and out["error_map"].get("shared_grid"))
    grid = ra.validation["grid"] if shared else None
    two_d = shared and grid.shape[1] == 2
    fig, axes = plt.subplots(1, 2 if two_d else 1, figsize=(11 if two_d else 6.5, 4.2), squeeze=False)
    ax = axes[0, 0]
    la = f"A: {_case_name(ra.config)} seed {(ra.config or {}).get('seed')}"
    lb = f"B: {_case_name(rb.config)} seed {(rb.config or {}).get('seed')}"
    for rec, lab, c in ((ra, la, "C0"), (rb, lb, "C1")):
        if rec.progress:
            ax.semilogy(rec.generations, rec.elite_mse, color=c, label=f"{lab} elite")
            ax.semilogy(rec.generations, rec.mean_mse, color=c, ls=":", alpha=0.7, label=f"{lab} mean")
    ax.set_xlabel("generation")
    ax.set_ylabel("validation-grid MSE")
    ax.set_title("elite MSE per generation")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if two_d:
        ax = axes[0, 1]
        xs, ys = np.unique(grid[:, 0]), np.unique(grid[:, 1])
        if xs.size * ys.size == grid.shape[0]:
            D = (ea[1] - eb[1]).reshape(xs.size, ys.size)
            lim = float(np.max(np.abs(D))) or 1.0
            m = ax.pcolormesh(xs, ys, D.T, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="auto")
            fig.colorbar(m, ax=ax, label="squared error A - B")
            names = (ra.validation.get("input_names") or ["x1", "x2"])
            ax.set_xlabel(names[0])
            ax.set_ylabel(names[1])
            ax.set_title("error map difference (A - B)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def cmd_compare(args) -> int:
    out = compare(args.a, args.b, png=args.png)
    if args.json:
        print(dumps(out))
        return EXIT_DAMAGED if out["damaged"] else 0
    print(f"A: {out['a']}\nB: {out['b']}")
    print(f"{'configuration':26s} {'A':>24s} {'B':>24s}")
    for k, v in out["config"].items():
        if k == "software":
            continue
        mark = "" if v["same"] else "  *"
        print(f"  {k:24s} {_fmt(v['a']):>24s} {_fmt(v['b']):>24s}{mark}")
    print(f"{'results':26s} {'A':>24s} {'B':>24s}")
    for k, v in out["results"].items():
        if isinstance(v["a"], dict) or isinstance(v["b"], dict):
            print(f"  {k}: A {_fmt(v['a'])} | B {_fmt(v['b'])}")
        else:
            print(f"  {k:24s} {_fmt(v['a']):>24s} {_fmt(v['b']):>24s}")
    em = out["error_map"]
    if em and em.get("shared_grid"):
        print(f"error maps on the shared {em['points']}-point grid: mean A - B {em['mean_difference']:.4g}, "
              f"max |A - B| {em['max_abs_difference']:.4g}, A better at {100 * em['fraction_a_better']:.0f} %")
    elif em:
        print("error maps: the runs have different validation grids; no difference map")
    if out["png"]:
        print(f"curves: {out['png']}")
    return EXIT_DAMAGED if out.get("damaged") else 0


# ----------------------------------------------------------------------------- replay
def replay(path, network=None, *, via_node: bool = False) -> dict:
    """Feed the record's inputs through a network (offline, or ``via_node``: through the
    surrogate node's ``predict_forward`` service, with an in-process node serving it)."""
    from tilt_surrogate.rbf import RBFNetwork

    rec = _read(path)
    if network is not None:  # a bad file is refused here, in one line, before any node starts
        net = RBFNetwork.load(network)
    elif rec.network is None:
        raise ValueError(f"{_path(path)} holds no /network message; give --network NET")
    else:
        net = RBFNetwork.from_dict(rec.network, source=f"/network of {_path(path)}")
    _check_replayable(rec, path, net)  # a bad record is refused before any node starts
    if not via_node:
        out = _replay(rec, path, net, network, None)
        out["via"] = "offline"
        return out
    import tempfile

    from tilt_surrogate.client import surrogate_predictor

    with tempfile.TemporaryDirectory() as tmp:
        net_file = network
        if net_file is None:
            net_file = Path(tmp) / "recorded_network.json"
            net_file.write_text(json.dumps(rec.network))
        with surrogate_predictor(net_file) as predict:
            out = _replay(rec, path, net, network, predict)
    out["via"] = "surrogate node (predict_forward)"
    return out


def _check_replayable(rec, path, net) -> None:
    """Refuse, before any node starts, a record that cannot be replayed through ``net``:
    nothing to replay, a time response whose settings do not hold, other input or output
    names, or a grid or truth that is not finite (a run's are: its MSE is). (A record whose
    model batches all fall outside the network's domain is still found out by _replay.)"""
    v = rec.validation or {}
    th, tr = rec.time_history, (rec.result or {}).get("time_response")
    if "grid" not in v and not rec.batches and not (th is not None and tr):
        raise ValueError(f"{_path(path)} has nothing to replay (no validation grid, model batches or time history)")
    if th is not None and tr:  # the time response's settings, as _replay integrates them
        states = sum(c.startswith("true.") for c in th["columns"])
        _time_settings(_path(path), tr, net.n_inputs, (th["data"].shape[0], states))
    if "grid" not in v:
        return
    _check_names(net, v.get("input_names"), v.get("output_names"))
    for what in ("grid", "truth"):
        bad = int(np.size(v[what]) - np.count_nonzero(np.isfinite(v[what])))
        if bad:
            raise ValueError(f"{_path(path)}: the recorded validation {what} holds {bad} non-finite value(s) "
                             f"(NaN or inf); the record is damaged or was not written by this suite")


def _replay(rec, path, net, network, predict) -> dict:
    """The replay of record ``rec`` through ``net`` (read from the file ``network``, or the
    record's own /network where that is None); ``predict`` replaces ``net.predict``."""
    out = {"file": str(_path(path)), "network": "recorded /network" if network is None else str(network),
           # as bag info: a damaged record replays what was read before the damage, exit 1
           "damaged": rec.damaged, "complete": bool(rec.complete),
           "grid": None, "batches": None, "time_history": None}
    recorded = (rec.result or {}).get("optimized", {}).get("mse")
    v = rec.validation or {}
    if "grid" in v:
        pred = (predict or net.predict)(v["grid"])
        # summed over outputs with the run's output weights, as the recorded MSE is (the
        # short-period case weights each output by 1 / its variance)
        w = np.asarray((rec.config or {}).get("output_weights") or np.ones(pred.shape[1]), dtype=float)
        if w.shape != (pred.shape[1],):
            w = np.ones(pred.shape[1])
        mse = float(np.mean(((pred - v["truth"]) ** 2) @ w))
        g = {"points": int(v["grid"].shape[0]), "mse": mse}
        if recorded is not None:
            g["recorded_mse"] = float(recorded)
            g["difference"] = mse - float(recorded)
        if "prediction" in v:
            g["max_abs_vs_recorded_prediction"] = float(np.max(np.abs(pred - v["prediction"])))
        out["grid"] = g
    if rec.batches:
        lo, hi = net.bounds[:, 0], net.bounds[:, 1]
        X = np.concatenate([b["inputs"] for b in rec.batches])
        Y = np.concatenate([b["outputs"] for b in rec.batches])
        ok = np.concatenate([b["ok"] for b in rec.batches])
        tol = 1e-9 * np.maximum(1.0, np.abs(net.bounds))
        inside = ok & np.all((X >= lo - tol[:, 0]) & (X <= hi + tol[:, 1]), axis=1)
        if X.shape[1] == net.n_inputs and inside.any():
            P = (predict or net.predict)(np.clip(X[inside], lo, hi))
            err = np.sum((P - Y[inside]) ** 2, axis=1)
            out["batches"] = {"messages": len(rec.batches), "points": int(X.shape[0]),
                              "points_used": int(inside.sum()), "mse": float(err.mean())}
    th = rec.time_history
    tr = (rec.result or {}).get("time_response")
    if th is not None and tr:  # (offline always: an RK4 step per service call would be slow)
        from tilt_optimizer.core.simulate import rk4, rms_error

        n = net.n_inputs
        cols = th["columns"]
        true = th["data"][:, [cols.index(c) for c in cols if c.startswith("true.")]]
        x0, dt_s, t_end_s = _time_settings(_path(path), tr, n, true.shape)
        _, x_net = rk4(lambda x, t: net.predict(x), x0, dt_s, t_end_s)
        rms = rms_error(true, x_net)
        names = [c.split(".", 1)[1] for c in cols if c.startswith("true.")][:n]
        t_out = {"steps": int(true.shape[0]), "rms_error": {k: float(r) for k, r in zip(names, rms)}}
        rec_rms = (tr.get("rms_error") or {}).get("optimized")
        if network is None and rec_rms:
            t_out["recorded_rms_error"] = rec_rms
            t_out["max_abs_difference"] = float(max(abs(t_out["rms_error"][k] - float(rec_rms[k])) for k in names))
        out["time_history"] = t_out
    if out["grid"] is None and out["batches"] is None and out["time_history"] is None:
        raise ValueError(f"{_path(path)} has nothing to replay (no validation grid, model batches or time history)")
    return out


#: the most RK4 steps `bag replay` integrates (the suite's time responses have 3,000)
MAX_REPLAY_STEPS = 100_000


def _time_settings(path, tr, n_inputs: int, true_shape) -> tuple[list, float, float]:
    """x0, dt_s and t_end_s of a record's time response, checked: finite, positive, x0 of
    the network's size, and a step count that is the recorded history's and at most
    :data:`MAX_REPLAY_STEPS` (a crafted record must not replay for minutes)."""
    where = f"{path}: /run_result time_response"
    if not isinstance(tr, dict):
        raise ValueError(f"{where} is not a JSON object")
    try:
        dt_s, t_end_s = float(tr["dt_s"]), float(tr["t_end_s"])
        x0 = [float(v) for v in tr["x0"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where} lacks or garbles x0, dt_s or t_end_s ({type(exc).__name__}: {exc})") from None
    if not (np.isfinite(dt_s) and np.isfinite(t_end_s) and dt_s > 0 and t_end_s > 0):
        raise ValueError(f"{where}: dt_s = {dt_s:g} and t_end_s = {t_end_s:g} must be finite and positive")
    if len(x0) != n_inputs or not np.all(np.isfinite(x0)):
        raise ValueError(f"{where}: x0 {x0} must be {n_inputs} finite numbers (the network's inputs)")
    steps = t_end_s / dt_s
    if steps > MAX_REPLAY_STEPS:
        raise ValueError(f"{where}: dt_s = {dt_s:g} s and t_end_s = {t_end_s:g} s make {steps:.3g} RK4 steps; "
                         f"replay integrates at most {MAX_REPLAY_STEPS}")
    if int(round(steps)) + 1 != true_shape[0] or true_shape[1] != n_inputs:
        raise ValueError(f"{where}: dt_s = {dt_s:g} s and t_end_s = {t_end_s:g} s make {int(round(steps))} steps "
                         f"of {n_inputs} states, the recorded /time_history has {true_shape[0] - 1} of "
                         f"{true_shape[1]}")
    return x0, dt_s, t_end_s


def _check_names(net, inputs, outputs) -> None:
    if inputs and list(net.input_names) != list(inputs):
        raise ValueError(f"network inputs {list(net.input_names)} do not match the record's {list(inputs)}")
    if outputs and list(net.output_names) != list(outputs):
        raise ValueError(f"network outputs {list(net.output_names)} do not match the record's {list(outputs)}")


def cmd_replay(args) -> int:
    out = replay(args.file, args.network, via_node=args.via_node)
    status = EXIT_DAMAGED if out["damaged"] else 0
    if args.json:
        print(dumps(out))
        return status
    print(f"{out['file']} through {out['network']} ({out['via']}):")
    if out["damaged"]:
        print(f"  DAMAGED in {out['damaged']}: only the messages read before the damage are replayed")
    elif not out["complete"]:
        print("  INCOMPLETE (cut short): only the messages it holds are replayed")
    g = out["grid"]
    if g:
        line = f"  validation grid ({g['points']} points): MSE {g['mse']:.10g}"
        if "recorded_mse" in g:
            line += f" (recorded {g['recorded_mse']:.10g}, difference {g['difference']:.3g})"
        print(line)
    b = out["batches"]
    if b:
        print(f"  recorded model batches ({b['messages']} messages, {b['points_used']} of {b['points']} points "
              f"inside the network's domain): MSE {b['mse']:.6g}")
    t = out["time_history"]
    if t:
        print(f"  time history ({t['steps']} steps) RMS error: " + ", ".join(f"{k} {v:.6g}" for k, v in
                                                                            t["rms_error"].items()))
        if "max_abs_difference" in t:
            print(f"    recorded RMS error {_fmt(t['recorded_rms_error'])} (max difference "
                  f"{t['max_abs_difference']:.3g})")
    return status


# ----------------------------------------------------------------------------- wiring
def _guard(fn):
    def run(args) -> int:
        try:
            return int(fn(args) or 0)
        except BrokenPipeError:  # stdout closed by the reader (| head): cli.main stops quietly
            raise
        except (ValueError, OSError, KeyError, RuntimeError, ImportError) as exc:  # RecordError is a ValueError
            return one_line_error(f"tiltrotor bag {args.bag_command}", exc)

    return run


def register(subparsers) -> None:
    p = subparsers.add_parser("bag", help="MCAP run records: info, compare, replay",
                              description="Read the MCAP run records (run.mcap) the suite writes. Records are "
                                          "only read, never written.")
    sub = p.add_subparsers(dest="bag_command", metavar="BAG_COMMAND")
    p.set_defaults(func=lambda a: (p.print_help(), EXIT_ERROR)[1])

    q = sub.add_parser("info", help="topics, counts, the run's configuration and results")
    q.add_argument("file", help="run.mcap, its run folder, or a rosbag2 folder holding one .mcap")
    q.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    q.set_defaults(func=_guard(cmd_info))

    q = sub.add_parser("compare", help="two runs side by side: configurations, results, curves, error maps")
    q.add_argument("a", help="first record (run.mcap or a folder, as for info)")
    q.add_argument("b", help="second record")
    q.add_argument("--png", help="write a PNG of the elite curves (and the error-map difference) to PATH (default: no PNG)")
    q.add_argument("--json", action="store_true", help="print the comparison as one JSON object on stdout")
    q.set_defaults(func=_guard(cmd_compare))

    q = sub.add_parser("replay", help="feed recorded inputs through a network; error against recorded truth")
    q.add_argument("file", help="record to replay (run.mcap or a folder, as for info)")
    q.add_argument("--network", help="network file (default: the network recorded in FILE)")
    q.add_argument("--via-node", action="store_true",
                   help="predict through the surrogate node's predict_forward service (an in-process node "
                        "serving the network; needs ROS 2) instead of offline")
    q.add_argument("--json", action="store_true", help="print the replay's result as one JSON object on stdout")
    q.set_defaults(func=_guard(cmd_replay))


def main(argv=None) -> int:
    from tilt_model.cli import ValueParser

    parser = ValueParser(prog="tiltrotor")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["bag", *(argv if argv is not None else sys.argv[1:])])
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
