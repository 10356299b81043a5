"""``tiltrotor``: the suite's command line.

    tiltrotor optimize CASE [--seed S] [--json] ...   DPSORK sample-pattern run + baselines
    tiltrotor study [--repeats R] ...                  the parameter study of Figures 9-10
    tiltrotor study --methods dpsork,pso,de CASE...    the optimizers compared over seeds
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
import sys

from tilt_msgs_py.jsonutil import dumps
from tilt_model.cli import ValueParser

from tilt_optimizer import __version__

from .common import (EXIT_USAGE, METHODS, WIDTH_METHODS, SEED_MAX, finite_float, folder_name, int_list, one_line_error,
                     positive, seed_type, summary_line)


def cmd_optimize(args) -> int:
    from tilt_optimizer.run.resume import resume_run
    from tilt_optimizer.run.runner import progress_printer, run_case
    from tilt_optimizer.run.settings import RunOutput, RunSettings

    if args.resume:
        # the recorded run decides every setting; refuse ones given again
        given = [flag for flag, value in (("--samples", args.samples), ("--particles", args.particles),
                                          ("--generations", args.generations), ("--step", args.step),
                                          ("--out", args.out), ("--bounds", args.bounds), ("--grid", args.grid),
                                          ("--width", args.width), ("--method", args.method),
                                          ("--polish", args.polish), ("--seed", args.seed),
                                          ("--random-draws", args.random_draws))
                 if value is not None]
        if args.no_record:
            given.append("--no-record (a resumed run is recorded: its record says where it stands)")
        if args.force:
            given.append("--force (a resume keeps the folder's files; it writes over none but its own)")
        if given:
            raise ValueError(f"--resume continues the recorded run with its own settings; drop {', '.join(given)}")
        from tilt_optimizer.run.resume import load_resume

        resumed = load_resume(args.resume)
        total = resumed.config.get("generations")
        if resumed.passed_over:  # said even with --quiet: the record resumed from is not run.mcap
            sys.stderr.write(f"tiltrotor optimize: {resumed.passed_over}: resuming from {resumed.path} instead\n")
        if not args.quiet:
            sys.stderr.write(f"tiltrotor optimize resuming {args.resume} from {resumed.path.name} "
                             f"(generation {resumed.state.generation} of {total})\n")
        result = resume_run(args.resume, args.case, figures=not args.no_figures, record=not args.no_record,
                            progress=None if args.quiet or not total else progress_printer(int(total)),
                            workers=args.workers)
    else:
        settings = RunSettings.resolve(args.case, seed=args.seed or 0, samples=args.samples, particles=args.particles,
                                       generations=args.generations, step=args.step,
                                       random_draws=30 if args.random_draws is None else args.random_draws,
                                       optimize_spread=args.optimize_spread,
                                       width=args.width, method=args.method, bounds=args.bounds, grid=args.grid,
                                       polish=args.polish)
        if not args.quiet:
            if args.optimize_spread:
                sys.stderr.write("tiltrotor optimize: --optimize-spread is deprecated, it means --width joint\n")
            given = [f"N = {settings.samples}" if settings.samples != settings.case.n_samples else "",
                     f"{settings.particles} particles" if settings.particles != settings.case.n_particles else "",
                     f"{settings.generations} generations" if settings.generations != settings.case.generations
                     else ""]
            given = ", ".join(v for v in given if v)
            sys.stderr.write(f"tiltrotor optimize {settings.case.name}: {settings.case.description} "
                             f"({'here ' + given + '; ' if given else ''}width {settings.width}, "
                             f"optimizer {settings.method})\n")
        output = RunOutput(folder=args.out, force=args.force, record=not args.no_record,
                           figures=not args.no_figures, workers=args.workers)
        result = run_case(settings, output,
                          progress=None if args.quiet else progress_printer(settings.generations))
    report = result.to_dict()
    if args.json:
        print(dumps(report))
    else:
        print(summary_line(report))
    return 0


def cmd_cases(args) -> int:
    from tilt_optimizer.experiments.cases import case_names, get_case

    rows = [get_case(n).describe() for n in case_names()]
    if args.json:
        print(dumps(rows))
    else:
        for r in rows:  # the set the fitness validates on: the tensor grid, or the case's Sobol set
            v = r.get("validation") or {}
            where = (f"Sobol {v['points']}" if v.get("kind") == "sobol"
                     else "grid " + "x".join(map(str, r["grid_shape"])))
            print(f"{r['name']:22s} N={r['n_samples']:<3d} {where:14s} {r['description']}")
    return 0


def _cmd_method_study(args) -> int:
    from tilt_optimizer.run.study_methods import run_method_study

    methods = tuple(m.strip() for m in (",".join(METHODS) if args.methods is None else args.methods).split(",")
                    if m.strip())
    if not methods:
        raise ValueError(f"--methods names no method; give some of {','.join(METHODS)}")
    cases = args.cases or [args.case or _PARAMETER_STUDY["case"]]
    folder = None
    if args.out:  # refused before the runs, not after them
        from pathlib import Path

        from tilt_optimizer.run.runner import prepare_run_dir

        folder = prepare_run_dir(Path(args.out), force=args.force, command="tiltrotor study", what="output folder", resumable=False)
    result = run_method_study(cases, methods=methods, seeds=args.seeds, seed=args.seed, width=args.width,
                              generations=args.generations, quiet=args.quiet, bounds=args.bounds, grid=args.grid)
    if folder is not None:
        from tilt_optimizer.run.runner import write_atomic

        write_atomic(folder / "study_methods.json", dumps(result, indent=1) + "\n")
        result["run_dir"] = str(folder)
    # the table: on stdout, or with --json on stderr (stdout is the JSON object alone)
    table = sys.stderr if args.json else sys.stdout
    if args.json:
        print(dumps(result))
    if args.json and args.quiet:
        return 0
    for c in result["cases"]:
        print(f"{c['case']}: N={c['samples']}, {c['particles']} particles x {c['generations']} generations, "
              f"width {c['width']}, polish {c.get('polish', 0)}, {result['seeds']} seeds from "
              f"{result['first_seed']}", file=table)
        print(f"  {'method':8s} {'median MSE':>11s} {'IQR':>23s} {'min..max':>23s} {'median test':>11s} "
              f"{'geomean/dpsork':>14s} {'Wilcoxon p':>10s}", file=table)
        for r in c["rows"]:
            ratio = r.get("geomean_ratio_to_dpsork")
            p = r.get("wilcoxon_p")
            print(f"  {r['method']:8s} {r['mse_median']:11.3e} {r['mse_q1']:11.3e}..{r['mse_q3']:<11.3e} "
                  f"{r['mse_min']:11.3e}..{r['mse_max']:<11.3e} {r['test_mse_median']:11.3e} "
                  f"{'' if ratio is None else format(ratio, '.3g'):>14s} {'' if p is None else format(p, '.3g'):>10s}",
                  file=table)
    return 0


def _check_seed_span(first: int, count: int, option: str) -> None:
    """Seeds first .. first + count - 1 must all be seeds a run accepts (uint32)."""
    if first + count - 1 > SEED_MAX:
        raise ValueError(f"--seed {first} with {option} {count} would use seeds up to {first + count - 1}, past "
                         f"{SEED_MAX} (seeds are uint32); give --seed at most {SEED_MAX - count + 1}")


#: the parameter study's own options and their defaults (None in the parser, so that the
#: optimizer comparison can refuse them rather than ignore them)
_PARAMETER_STUDY = {"case": "peaks20", "samples_list": [10, 20, 40, 80], "particles_list": [5, 10, 20, 40],
                    "repeats": 3}


def cmd_study(args) -> int:
    if args.methods is not None or args.cases:
        if args.case is not None and args.cases:
            raise ValueError(f"--case {args.case} and CASE {' '.join(args.cases)} both name the comparison's "
                             "cases; give CASE... only")
        given = [f"--{k.replace('_', '-')}" for k in _PARAMETER_STUDY if k != "case" and getattr(args, k) is not None]
        if given:
            raise ValueError(f"{', '.join(given)} {'is' if len(given) == 1 else 'are'} the parameter study's; the "
                             "optimizer comparison (--methods / CASE...) runs each case with --seeds seeds: drop it")
        _check_seed_span(args.seed, args.seeds, "--seeds")
        return _cmd_method_study(args)
    for k, default in _PARAMETER_STUDY.items():
        if getattr(args, k) is None:
            setattr(args, k, default)
    _check_seed_span(args.seed, args.repeats, "--repeats")
    if args.bounds is not None or args.grid is not None:
        raise ValueError("--bounds / --grid are for module:function plants in the optimizer comparison "
                         "(study --methods ... CASE); the parameter study runs a registered --case")
    from tilt_optimizer.run.study import run_study

    result = run_study(
        case=args.case,
        samples=args.samples_list,
        particles=args.particles_list,
        repeats=args.repeats,
        generations=args.generations or 200,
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
    parser = ValueParser(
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
    p.add_argument("--samples", type=positive("--samples"), help="N, samples in the pattern (default: the case's)")
    p.add_argument("--particles", type=positive("--particles"), help="swarm size (default 20, Table 1)")
    p.add_argument("--generations", type=positive("--generations"), help="generations (default 200, Table 1)")
    p.add_argument("--step", type=finite_float("--step", 0.0, shown="(0, 100]"),  # above 100: RunSettings.check
                   help="RK4 step h of eq. (20), in (0, 100] (default: see docs/method.md)")
    p.add_argument("--seed", type=seed_type(), help="master seed; same seed, same numbers (default 0)")
    p.add_argument("--random-draws", type=positive("--random-draws"), help="random patterns in the baseline (default 30)")
    p.add_argument("--bounds", help="for module:function plants: 'lo,hi;lo,hi;...' per input")
    p.add_argument("--grid", type=positive("--grid"), help="for module:function plants: validation grid points per input (a grid of more than "
                        "4,096 points, up to 50,000, is replaced by a fixed 4,096-point Sobol set; the report's validation says "
                        "which; a larger grid is refused)")
    p.add_argument("--out", type=folder_name(), help="run folder (default runs/<case>_seed<S>_<time>)")
    p.add_argument("--force", action="store_true",
                   help="replace the run in a folder that already holds files: the suite's files of the earlier "
                        "run are removed before this one starts (other files are kept)")
    p.add_argument("--resume", metavar="RUN_DIR", type=folder_name("--resume"),
                   help="continue a killed run from its run.mcap record")
    p.add_argument("--width", choices=WIDTH_METHODS, metavar="{" + ",".join(WIDTH_METHODS) + "}",
                   help="how each pattern's RBF width is chosen (default: the case's, else joint): joint = the "
                        "swarm carries one log-width per input with the pattern (1/8x..32x the rule N^(-1/d)); "
                        "search = a bounded log-spread search inside every fitness; rule = the fixed N^(-1/d), "
                        "the paper-exact comparison; multiscale = OLS over every sample at 9 widths; "
                        "joint-multiscale = joint's carried widths, multi-scale network; adaptive = each particle "
                        "picks joint or joint-multiscale. Every baseline gets the same selection "
                        "(docs/method.md, 'Width selection')")
    p.add_argument("--method", choices=METHODS,
                   help="optimizer: dpsork (the paper's RK4 PSO, default), pso (plain PSO, eq. 18) or de "
                        "(scipy.optimize.differential_evolution, population = --particles); same bounds and budget")
    p.add_argument("--polish", type=positive("--polish", low=0), metavar="EVALS",
                   help="fitness evaluations of the final local CMA-ES search from the best pattern, for the "
                        "optimizer and the PSO baseline alike (0: none; default: as many as the swarm's for a "
                        "pattern of at most 64 coordinates, N x inputs, else none; docs/method.md, 'Polish')")
    p.add_argument("--optimize-spread", action="store_true",
                   help="deprecated: the older name of --width joint")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-record", action="store_true", help="skip the MCAP run record")
    p.add_argument("--workers", type=positive("--workers", high=8), default=None,
                   help="threads, 1-8: the baselines (PSO, the random draws in two halves, LHS + Sobol) run "
                        "beside the optimizer on workers - 1 threads; 1 runs everything in turn (default 2 where "
                        "this process may use two cores); the numbers are the same for any value")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_optimize)

    p = sub.add_parser("cases", help="list the cases")
    p.add_argument("--json", action="store_true", help="print the cases as JSON")
    p.set_defaults(func=cmd_cases)

    p = sub.add_parser("study", help="parameter study (paper Figures 9-10), or the optimizers compared "
                                     "(--methods, CASE...)",
                       description="Without CASE or --methods: repeat DPSORK runs on a case while varying N "
                                   "(particles fixed at 20) and the particle number (N fixed at 40), as the "
                                   "paper's section 3.2.2 (the rule's widths, no polish; the case's output "
                                   "weights and validation set); writes study.json and study_samples.png / "
                                   "study_particles.png. With CASE... or --methods: run each case with each "
                                   "optimizer for --seeds seeds (the case's settings, no baselines) and print "
                                   "per method the median MSE over the seeds, its spread (quartiles, min..max), "
                                   "the geometric mean of the per-seed ratio to DPSORK and a paired Wilcoxon "
                                   "signed-rank test against DPSORK (scipy.stats.wilcoxon); a line per run on "
                                   "stderr; --out writes study_methods.json.")
    p.add_argument("cases", nargs="*", metavar="CASE", help="cases for the optimizer comparison")
    p.add_argument("--methods", help="comma-separated optimizers to compare: dpsork,pso,de (the default)")
    p.add_argument("--seeds", type=positive("--seeds"), default=10,
                   help="seeds per case and method in the comparison (default 10; seed, seed + 1, ...)")
    p.add_argument("--width", choices=WIDTH_METHODS, help="width method of the comparison (default: each case's)")
    p.add_argument("--bounds", help="for module:function plants in the comparison: 'lo,hi;lo,hi;...' per input")
    p.add_argument("--grid", type=positive("--grid"),
                   help="for module:function plants in the comparison: validation grid points per input")
    p.add_argument("--case", help="case of the parameter study (default peaks20, as the paper)")
    p.add_argument("--samples-list", type=int_list("--samples-list"),
                   help="comma-separated N values (paper: 10..140; default 10,20,40,80)")
    p.add_argument("--particles-list", type=int_list("--particles-list"),
                   help="comma-separated particle numbers (paper: 5..45; default 5,10,20,40)")
    p.add_argument("--repeats", type=positive("--repeats"), help="runs per setting (paper: 30; default 3)")
    p.add_argument("--generations", type=positive("--generations"),
                   help="generations per run (default 200; the comparison: the case's)")
    p.add_argument("--seed", type=seed_type(), default=0, help="first seed; repeat r uses seed + r (default 0)")
    p.add_argument("--out", type=folder_name(), help="output folder (default runs/study_<case>_<time>)")
    p.add_argument("--force", action="store_true", help="write into a folder that already holds files")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_study)

    from tilt_model import cli as model_cli

    from . import bag_cli, fly, launcher, simulate_cli

    for mod in (model_cli, simulate_cli, launcher, bag_cli):
        mod.register(sub)
    fly.add_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt as exc:  # Ctrl-C: 130; SIGTERM / SIGHUP of a launch: 143 / 129, as a shell says
        import signal

        signum = int(getattr(exc, "signum", signal.SIGINT))
        sys.stderr.write("tiltrotor: interrupted\n" if signum == signal.SIGINT else
                         f"tiltrotor: stopped by {signal.Signals(signum).name}\n")
        return 128 + signum
    except BrokenPipeError:  # stdout closed by the reader (| head): as other tools, stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        return 141
    except Exception as exc:  # noqa: BLE001 - one line naming the problem, never a traceback
        return one_line_error(f"tiltrotor {args.command}", exc)

if __name__ == "__main__":
    sys.exit(main())
