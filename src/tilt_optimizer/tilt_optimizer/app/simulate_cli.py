"""``tiltrotor simulate short-period|ndi``: the paper's Figure 27-28 study and the in-loop use.

    tiltrotor simulate short-period --seed 1 [--run RUN_DIR] [--json]
    tiltrotor simulate ndi --seed 1 [--run RUN_DIR] [--json]

Without ``--run`` the ``xv15-short-period`` case is optimized first (DPSORK, N = 17,
16 neurons; its run folder receives the simulation files too); with ``--run`` the networks
``network.json`` (optimized) and ``network_random.json`` (random pattern, median draw) of an
earlier run of that case are used.
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from tilt_msgs_py.jsonutil import dumps, to_jsonable

CASE = "xv15-short-period"


def _networks(args):
    from tilt_surrogate.rbf import RBFNetwork

    from tilt_optimizer.run.runner import progress_printer, run_case
    from tilt_optimizer.run.settings import RunOutput, RunSettings

    if args.run:
        given = [flag for flag, v in (("--seed", args.seed), ("--generations", args.generations), ("--out", args.out))
                 if v is not None]
        if given:
            raise ValueError(f"--run uses that run's networks as they are; drop {', '.join(given)}")
        run_dir = Path(args.run).resolve()
        report_path = run_dir / "report.json"
        if report_path.exists():
            earlier = json.loads(report_path.read_text())
            if earlier.get("case") != CASE:
                raise ValueError(f"{run_dir} is a run of {earlier.get('case')!r}, not of {CASE!r}")
            args.seed = earlier.get("seed", 0)  # the networks' seed
        from tilt_optimizer.experiments.cases import get_case

        plant = get_case(CASE).plant()
        nets = {}
        for label, name in (("optimized", "network.json"), ("random", "network_random.json")):
            nets[label] = RBFNetwork.load(run_dir / name)
            _check_network(nets[label], plant, run_dir / name)  # at once, before any simulation
        return nets, run_dir, None
    args.seed = 0 if args.seed is None else args.seed
    if not args.quiet:
        sys.stderr.write(f"optimizing the sample pattern of {CASE} (seed {args.seed}) ...\n")
    gens = args.generations
    settings = RunSettings.resolve(CASE, seed=args.seed, generations=gens)
    report = run_case(settings, RunOutput(folder=args.out, force=args.force),
                      progress=None if args.quiet else progress_printer(settings.generations)).to_dict()
    run_dir = Path(report["run_dir"])
    nets = {"optimized": RBFNetwork.load(run_dir / "network.json"),
            "random": RBFNetwork.load(run_dir / "network_random.json")}
    return nets, run_dir, report


def _check_network(net, plant, path) -> None:
    """Refuse a network whose inputs or outputs are not the case plant's, by name and in
    order (a network with swapped inputs would simulate, wrongly, without complaint)."""
    for what, got, want in (("inputs", list(net.input_names), list(plant.input_names)),
                            ("outputs", list(net.output_names), list(plant.output_names))):
        if got != want:
            raise ValueError(f"{path}: the network's {what} are {got}; {CASE} needs {want}, in that order "
                             f"(a network of another case, or one with its {what} swapped?)")


def _held(plant):
    held = plant.describe()["held_at"]
    return float(held["w"]), float(held["delta_lon"])


def _plot_short_period(path, sim):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8), sharex=True)
    t = sim["t_s"]
    axes[0].plot(t, sim["delta_lon_deg"], "k")
    axes[0].set_ylabel("delta_lon [deg]")
    styles = {"true": ("k", "-"), "optimized": ("tab:green", "--"), "random": ("tab:red", ":")}
    for j, name in enumerate(("w [m/s]", "q [rad/s]")):
        for lab in ("true", "optimized", "random"):
            c, ls = styles[lab]
            axes[j + 1].plot(t, sim[lab][:, j], color=c, ls=ls, label=lab)
        ref = sim["true"][:, j]
        pad = 0.5 * (ref.max() - ref.min()) + 1e-6
        axes[j + 1].set_ylim(ref.min() - pad, ref.max() + pad)
        axes[j + 1].set_ylabel(name)
    axes[1].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    rms = sim["rms_error"]
    fig.suptitle("XV-15 short period, nacelle 30 deg, u = 59 m/s: square-wave delta_lon\n"
                 f"RMS error in q: optimized {rms['optimized']['q']:.3g}, random {rms['random']['q']:.3g} rad/s")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_ndi(path, res):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
    t = res["t_s"]
    a.plot(t, res["q_ref"], "k", lw=1, label="q command")
    styles = {"true_inverse": ("k", "-"), "optimized": ("tab:green", "--"), "random": ("tab:red", ":")}
    for j, lab in enumerate(res["labels"]):
        c, ls = styles.get(lab, (None, "-"))
        a.plot(t, res["states"][:, j, 1], color=c, ls=ls, label=f"{lab} (RMS {res['rms_tracking_error'][lab]:.3g})")
        b.plot(t, res["controls"][:, j], color=c, ls=ls, label=lab)
    a.set_ylabel("q [rad/s]")
    a.legend(fontsize=8)
    b.set_ylabel("delta_lon [deg]")
    b.set_xlabel("t [s]")
    fig.suptitle("pitch-rate loop by dynamic inversion on the true XV-15 short-period model")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def cmd_simulate(args) -> int:
    from tilt_optimizer.experiments.cases import get_case
    from tilt_optimizer.experiments.short_period import ndi_loops, simulate_short_period

    from tilt_optimizer.run.recorder import RunRecorder

    stem = "short_period" if args.which == "short-period" else "ndi"
    if args.run:
        taken = [f"{stem}{ext}" for ext in (".json", ".csv", ".png", ".mcap") if (Path(args.run) / f"{stem}{ext}").exists()]
        if taken and not args.force:
            raise ValueError(f"{args.run} already holds {', '.join(taken)}; use --force to overwrite them")
    nets, run_dir, report = _networks(args)
    case = get_case(CASE)
    recorder = RunRecorder(run_dir / f"{stem}.mcap")
    plant = recorder.wrap_plant(case.plant())  # every true-model query goes into the record
    recorder.config({"case": case.describe(), "seed": args.seed, "simulation": args.which,
                     "networks": {k: {"n_neurons": v.n_neurons, "spread": v.spread_} for k, v in nets.items()},
                     "run_dir": str(run_dir)})
    w_trim, d_trim = _held(plant)
    if args.which == "short-period":
        sim = simulate_short_period(plant, nets, w_trim=w_trim, delta_lon_trim=d_trim)
        history = {"t_s": sim["t_s"]}
        for lab in ("true", "optimized", "random"):
            history[lab] = np.column_stack([sim[lab], sim["delta_lon_deg"]])  # (w, q, delta_lon)
        with open(run_dir / "short_period.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "delta_lon_deg"] + [f"{lab}.{s}" for lab in ("true", "optimized", "random")
                                                   for s in ("w_mps", "q_radps")])
            for i, t in enumerate(sim["t_s"]):
                w.writerow([f"{t:.2f}", repr(float(sim["delta_lon_deg"][i]))]
                           + [repr(float(sim[lab][i, j])) for lab in ("true", "optimized", "random") for j in (0, 1)])
        _plot_short_period(run_dir / "short_period.png", sim)
        out = {"case": CASE, "seed": args.seed, "run_dir": str(run_dir), "rms_error": sim["rms_error"],
               "dt_s": 0.01, "t_end_s": float(sim["t_s"][-1]), "files": ["short_period.csv", "short_period.png"]}
        name = "short_period.json"
    else:
        res = ndi_loops(plant, nets, w_trim=w_trim, delta_lon_trim=d_trim)
        history = {"t_s": res["t_s"]}
        for j, lab in enumerate(res["labels"]):
            history[lab] = np.column_stack([res["states"][:, j, :], res["controls"][:, j]])  # (w, q, delta_lon)
        with open(run_dir / "ndi.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "q_ref_radps"] + [f"{lab}.{s}" for lab in res["labels"]
                                                 for s in ("w_mps", "q_radps", "delta_lon_deg")])
            for i, t in enumerate(res["t_s"]):
                w.writerow([f"{t:.2f}", repr(float(res["q_ref"][i]))]
                           + [repr(float(v)) for j in range(len(res["labels"]))
                              for v in (res["states"][i, j, 0], res["states"][i, j, 1], res["controls"][i, j])])
        _plot_ndi(run_dir / "ndi.png", res)
        rms = res["rms_tracking_error"]
        out = {"case": CASE, "seed": args.seed, "run_dir": str(run_dir),
               "rms_tracking_error": {"network": rms["optimized"], "random_network": rms["random"],
                                      "true_inverse": rms["true_inverse"]},
               "saturated_steps": res["saturated_steps"], "gain_per_s": 8.0, "dt_s": 0.01,
               "files": ["ndi.csv", "ndi.png"]}
        name = "ndi.json"
    if report is not None:
        out["optimized_mse"] = report["optimized"]["mse"]
        out["random_mse_mean"] = report["baselines"]["random"]["mse_mean"]
    out["files"] += [f"{stem}.mcap", name]
    recorder.result(to_jsonable(out), time_response=history)
    recorder.close()
    with open(run_dir / name, "w") as fh:
        fh.write(dumps(out, indent=1))
    if args.json:
        print(dumps(out))
    elif args.which == "short-period":
        for lab, r in out["rms_error"].items():
            print(f"RMS error of the {lab} network: w {r['w']:.4g} m/s, q {r['q']:.4g} rad/s")
        print(f"files in {run_dir}: {', '.join(out['files'])}")
    else:
        for lab, v in out["rms_tracking_error"].items():
            print(f"RMS tracking error in q, {lab}: {v:.4g} rad/s")
        print(f"files in {run_dir}: {', '.join(out['files'])}")
    return 0


def register(sub) -> None:
    import argparse

    from .common import folder_name, positive, seed_type

    p = sub.add_parser("simulate", help="short-period time response and dynamic-inversion loop (XV-15)",
                       description=__doc__.replace("``", "'"), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("which", choices=["short-period", "ndi"], help="the time response or the NDI loop")
    p.add_argument("--seed", type=seed_type(), help="seed of the optimization (default 0; not with --run)")
    p.add_argument("--run", type=folder_name("--run"), help="use the networks of an earlier xv15-short-period run folder")
    p.add_argument("--generations", type=positive("--generations"), help="DPSORK generations when optimizing (default 200)")
    p.add_argument("--out", type=folder_name(), help="run folder for the optimization (default runs/...)")
    p.add_argument("--force", action="store_true", help="overwrite earlier simulation files in the run folder")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_simulate)
