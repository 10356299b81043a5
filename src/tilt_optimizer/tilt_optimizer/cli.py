"""``tiltrotor``: the suite's command line.

    tiltrotor optimize CASE [--seed S] [--json] ...   DPSORK sample-pattern run + baselines
    tiltrotor study [--repeats R] ...                  the parameter study of Figures 9-10
    tiltrotor cases                                    list the cases
    tiltrotor trim / field                             the XV-15 model (tilt_model.cli)
    tiltrotor launch CASE                              the ROS 2 node suite (launcher)
    tiltrotor bag info|compare|replay                  MCAP run records

Progress goes to stderr and results to stdout, so ``--json`` output stays parseable.
Errors print one line naming the problem and exit with status 2 (``TILTROTOR_DEBUG=1``
shows the traceback instead).
"""
from __future__ import annotations

import argparse
import os
import sys

from tilt_msgs_py.jsonutil import dumps

from . import __version__

EXIT_USAGE = 2


def _parse_bounds(text: str | None):
    if text is None:
        return None
    try:
        pairs = [tuple(float(v) for v in part.split(",")) for part in text.split(";") if part.strip()]
    except ValueError as exc:
        raise ValueError(f"--bounds {text!r}: expected 'lo,hi;lo,hi;...' ({exc})") from None
    if not pairs or any(len(p) != 2 for p in pairs):
        raise ValueError(f"--bounds {text!r}: expected 'lo,hi;lo,hi;...'")
    for i, (lo, hi) in enumerate(pairs):
        if not lo < hi:
            raise ValueError(f"--bounds: input {i + 1} has lower >= upper ({lo} >= {hi})")
    return pairs


def _resolve_case(args):
    from tilt_model.plant import load_plant_spec

    from .cases import custom_case, get_case

    if ":" in args.case:
        bounds = _parse_bounds(args.bounds)
        plant = load_plant_spec(args.case, bounds)
        spec = {"spec": args.case, "bounds": bounds, "grid": args.grid}
        return custom_case(plant, args.samples, args.grid, spec=spec)
    for flag, value in (("--bounds", args.bounds), ("--grid", args.grid)):
        if value is not None:
            raise ValueError(f"{flag} is for a plant given as module:function, not for the named case {args.case!r}")
    return get_case(args.case)


def _positive(name):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be at least 1, got {v}")
        return v
    return parse


def _int_list(name):
    def parse(text):
        try:
            vals = [int(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be comma-separated whole numbers, got {text!r}") from None
        if not vals or min(vals) < 1:
            raise argparse.ArgumentTypeError(f"{name} needs positive whole numbers, got {text!r}")
        return vals
    return parse


def _g(v, fmt=".3e") -> str:
    """A number for the summary; "n/a" where the report holds null (a non-finite value)."""
    return "n/a" if v is None else format(v, fmt)


def _summary_line(report: dict) -> str:
    b = report.get("baselines", {})
    o = report["optimized"]
    parts = [f"{report['case']}: N={report['samples']} seed={report['seed']}",
             f"optimized MSE {_g(o['mse'])} (test {_g(o['test_mse'])})"]
    if b:
        parts.append(f"random mean {_g(b['random']['mse_mean'])} / median {_g(b['random']['mse_median'])}")
        parts.append(f"LHS {_g(b['lhs']['mse'])}  Sobol {_g(b['sobol']['mse'])}  PSO {_g(b['pso']['mse'])}")
        parts.append(f"random mean / optimized = {_g(report.get('ratio_random_mean_to_optimized'), '.1f')}x on the "
                     f"grid; random median / optimized = "
                     f"{_g(report.get('ratio_random_median_to_optimized_test'), '.1f')}x on the independent test set")
    if report.get("optimized_with_spread"):
        w = report["optimized_with_spread"]
        parts.append(f"with the spread optimized too: MSE {_g(w['mse'])} (test {_g(w['test_mse'])}), "
                     f"spread {_g(w['spread'], '.4g')} (rule {_g(w['rule_spread'], '.4g')})")
    parts.append(f"optimizer {_g(report['wall_s'], '.2f')} s, {report['evaluations']} fitness evaluations"
                 + (f" (resumed from generation {report['resumed_from_generation']})"
                    if report.get("resumed_from_generation") else ""))
    if report.get("time_response"):
        for lab, rms in report["time_response"]["rms_error"].items():
            parts.append(f"time response RMS error, {lab}: " + ", ".join(f"{k} {_g(v, '.3g')}" for k, v in rms.items()))
    parts.append(f"run folder: {report['run_dir']}")
    return "\n".join(parts)


def _resume_settings(args):
    """For --resume: the recorded run decides every setting; refuse ones given again."""
    from tilt_msgs_py.record import load_resume

    given = [flag for flag, value in (("--samples", args.samples), ("--particles", args.particles),
                                      ("--generations", args.generations), ("--step", args.step),
                                      ("--out", args.out), ("--bounds", args.bounds), ("--grid", args.grid))
             if value is not None]
    if given:
        raise ValueError(f"--resume continues the recorded run with its own settings; drop {', '.join(given)}")
    cfg = load_resume(args.resume).config
    # the name the record knows the case by (a module:function plant is known by its function)
    wanted = args.case.split(":", 1)[1].split(".")[-1] if ":" in args.case else args.case
    return wanted, int(cfg["generations"])


def cmd_optimize(args) -> int:
    from .run import progress_printer, run_case

    if args.resume:
        case, generations = _resume_settings(args)
        label = f"resuming {args.resume}"
    else:
        case = _resolve_case(args)
        generations = case.generations if args.generations is None else args.generations
        label = f"{case.name}: {case.description}"
    if not args.quiet:
        sys.stderr.write(f"tiltrotor optimize {label}\n")
    report = run_case(
        case,
        seed=args.seed,
        out_dir=args.out,
        force=args.force,
        samples=args.samples,
        particles=args.particles,
        generations=args.generations,
        step=args.step,
        random_draws=args.random_draws,
        figures=not args.no_figures,
        progress=None if args.quiet else progress_printer(generations),
        record=not args.no_record,
        resume=args.resume,
        optimize_spread=args.optimize_spread,
    )
    if args.json:
        print(dumps(report))
    else:
        print(_summary_line(report))
    return 0


def cmd_cases(args) -> int:
    from .cases import case_names, get_case

    rows = [get_case(n).describe() for n in case_names()]
    if args.json:
        print(dumps(rows))
    else:
        for r in rows:
            print(f"{r['name']:22s} N={r['n_samples']:<3d} grid {'x'.join(map(str, r['grid_shape'])):9s} {r['description']}")
    return 0


def cmd_study(args) -> int:
    from .study import run_study

    result = run_study(
        case=args.case,
        samples=args.samples_list,
        particles=args.particles_list,
        repeats=args.repeats,
        generations=args.generations,
        seed=args.seed,
        out_dir=args.out,
        force=args.force,
        quiet=args.quiet,
    )
    if args.json:
        print(dumps(result))
    else:
        for part in ("samples", "particles"):
            for row in result[part]:
                print(f"{part:9s} {row['value']:4d}: final elite MSE mean {row['final_mean']:.3e} "
                      f"[min {row['final_min']:.3e}, max {row['final_max']:.3e}] over {row['repeats']} runs")
        print(f"figures: {', '.join(result['figures'])} in {result['run_dir']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tiltrotor",
        description="Training-sample-pattern optimization (DPSORK) of RBF surrogates for tiltrotor "
                    "flight dynamics: the optimizer, the XV-15 model, the ROS 2 suite and its records.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("optimize", help="optimize the sample pattern of a case and compare with baselines",
                       description="Run DPSORK (paper eqs. 19-21, Table 1) on a case's sample-pattern problem "
                                   "(eq. 17), then the baselines at the same N and network setting: random "
                                   "patterns, Latin hypercube, Sobol and plain PSO (eq. 18). Writes the network, "
                                   "the pattern (CSV), report.json, PNG figures and run.mcap into the run folder.")
    p.add_argument("case", help="case name (see 'tiltrotor cases') or a plant as module:function (with --bounds)")
    p.add_argument("--samples", type=_positive("--samples"), help="N, samples in the pattern (default: the case's)")
    p.add_argument("--particles", type=_positive("--particles"), help="swarm size (default 20, Table 1)")
    p.add_argument("--generations", type=_positive("--generations"), help="generations (default 200, Table 1)")
    p.add_argument("--step", type=float, help="RK4 step h of eq. (20) (default: see docs/method.md)")
    p.add_argument("--seed", type=int, default=0, help="master seed; same seed, same numbers (default 0)")
    p.add_argument("--random-draws", type=_positive("--random-draws"), default=30, help="random patterns in the baseline (default 30)")
    p.add_argument("--bounds", help="for module:function plants: 'lo,hi;lo,hi;...' per input")
    p.add_argument("--grid", type=_positive("--grid"), help="for module:function plants: validation grid points per input")
    p.add_argument("--out", help="run folder (default runs/<case>_seed<S>_<time>)")
    p.add_argument("--force", action="store_true", help="write into a run folder that already holds files")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue a killed run from its run.mcap record")
    p.add_argument("--optimize-spread", action="store_true",
                   help="also optimize the RBF spread with the pattern; reported apart as optimized_with_spread")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-record", action="store_true", help="skip the MCAP run record")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser("cases", help="list the cases")
    p.add_argument("--json", action="store_true", help="print the cases as JSON")
    p.set_defaults(func=cmd_cases)

    p = sub.add_parser("study", help="parameter study of sample and particle numbers (paper Figures 9-10)",
                       description="Repeat DPSORK runs on a case while varying N (particles fixed at 20) and the "
                                   "particle number (N fixed at 40), as the paper's section 3.2.2; writes "
                                   "study.json and study_samples.png / study_particles.png.")
    p.add_argument("--case", default="peaks20", help="case to study (default peaks20, as the paper)")
    p.add_argument("--samples-list", type=_int_list("--samples-list"), default=[10, 20, 40, 80],
                   help="comma-separated N values (paper: 10..140; default 10,20,40,80)")
    p.add_argument("--particles-list", type=_int_list("--particles-list"), default=[5, 10, 20, 40],
                   help="comma-separated particle numbers (paper: 5..45; default 5,10,20,40)")
    p.add_argument("--repeats", type=_positive("--repeats"), default=3, help="runs per setting (paper: 30; default 3)")
    p.add_argument("--generations", type=_positive("--generations"), default=200, help="generations per run (default 200)")
    p.add_argument("--seed", type=int, default=0, help="first seed; repeat r uses seed + r (default 0)")
    p.add_argument("--out", help="output folder (default runs/study_<case>_<time>)")
    p.add_argument("--force", action="store_true", help="write into a folder that already holds files")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_study)

    from tilt_model import cli as model_cli

    from . import bag_cli, launcher, simulate_cli

    for mod in (model_cli, simulate_cli, launcher, bag_cli):
        mod.register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        sys.stderr.write("tiltrotor: interrupted\n")
        return 130
    except Exception as exc:  # noqa: BLE001 - one line naming the problem, never a traceback
        if os.environ.get("TILTROTOR_DEBUG"):
            raise
        kind = "" if isinstance(exc, (ValueError, RuntimeError, OSError, LookupError)) else f"{type(exc).__name__}: "
        sys.stderr.write(f"tiltrotor {args.command}: error: {kind}{exc}\n")
        return EXIT_USAGE

if __name__ == "__main__":
    sys.exit(main())
