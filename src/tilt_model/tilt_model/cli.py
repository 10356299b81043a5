"""``tiltrotor trim``, ``tiltrotor field`` and ``tiltrotor validate``: the XV-15 model
from the command line.

The ``tiltrotor`` entry point (tilt_optimizer.cli) calls :func:`register` to add these
subcommands; ``python -m tilt_model.cli trim ...`` runs them standalone through
:func:`main`.  Results go to stdout, progress to stderr; a bad argument prints one line to
stderr and exits with code 2; a trim that does not exist exits with code 1 (its report is
still printed).
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys

import numpy as np

from tilt_msgs_py.jsonutil import dumps

EXIT_OK, EXIT_NO_TRIM, EXIT_USAGE = 0, 1, 2


class CliError(Exception):
    pass


def _err(msg: str, command: str = "") -> int:
    print(f"tiltrotor{' ' + command if command else ''}: error: {msg}", file=sys.stderr)
    return EXIT_USAGE


def _cpus() -> int:
    """CPUs this process may run on (its affinity where the OS says)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _workers_arg(text: str) -> int:
    """--workers: a whole number of processes, 1..64."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes, got {text!r}") from None
    if not 1 <= n <= 64:
        raise argparse.ArgumentTypeError(f"expected 1..64 processes, got {n}")
    return n


def check_output_file(option: str, path: str) -> str:
    """An output file's folder must exist (checked before any work, not after); a figure's
    name must end in a format matplotlib writes. Returns the name that will be written
    (a figure's with ``.png`` added where it has no extension)."""
    if not str(path).strip():
        raise CliError(f"{option} needs a file name, got an empty one")
    if os.path.isdir(path):
        raise CliError(f"cannot write {option} {path}: it is a folder")
    if option == "--png":
        path = _figure_name(option, path)
        if os.path.isdir(path):
            raise CliError(f"cannot write {option} {path}: it is a folder")
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise CliError(f"cannot write {option} {path}: folder {d} does not exist")
    return str(path)


def _figure_name(option: str, path: str) -> str:
    """``path`` (not empty: :func:`check_output_file` checks) must end in an image format
    matplotlib writes (``.png``, ``.pdf``, ``.svg``, ...), so a figure is never refused
    after the work that precedes it. Returns the file name to write and to report: ``path``,
    or ``path.png`` where it has no extension (what matplotlib would have written; the
    reports named the file without it)."""
    from matplotlib.backend_bases import FigureCanvasBase

    path = str(path)
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    formats = FigureCanvasBase.get_supported_filetypes()
    if not ext:
        return path.rstrip(".") + ".png"
    if ext not in formats:
        raise CliError(f"cannot write {option} {path}: '.{ext}' is not an image format matplotlib writes "
                       f"(use .png; also {', '.join(sorted(formats))})")
    return path


def _check_trim_args(nac, V, elevator_gearing=None):
    if elevator_gearing is not None and not (math.isfinite(elevator_gearing) and abs(elevator_gearing) <= 10.0):
        raise CliError(f"--elevator-gearing must be a finite number within -10..10 deg per deg, got {elevator_gearing}")
    if not math.isfinite(nac) or not 0.0 <= nac <= 90.0:
        raise CliError(f"--nacelle-deg must be within 0..90 deg (0 helicopter, 90 airplane), got {nac}")
    if not math.isfinite(V) or not 0.0 <= V <= 140.0:
        raise CliError(f"--airspeed-mps must be within 0..140 m/s, got {V}")


def cmd_corridor(args) -> int:
    from .xv15.trim import paper_corridor_sweep
    print("trimming hover and the paper's corridor (nacelle 30 deg 37.9-79.6 m/s, "
          "70 deg 64-90 m/s, every 5 m/s)", file=sys.stderr)
    res = paper_corridor_sweep()
    if args.json:
        print(dumps([r.to_dict() for r in res], indent=2))
    else:
        print(f"{'nacelle':>7} {'V m/s':>6} {'conv':>5} {'residual':>9} {'col':>6} {'lon':>6} "
              f"{'ele':>6} {'theta':>6} {'alpha_w':>7} {'P kW':>6}")
        for r in res:
            d = r.diagnostics
            print(f"{r.nacelle_deg:7.0f} {r.airspeed_mps:6.1f} {str(r.converged):>5} {r.residual:9.1e} "
                  f"{r.controls['delta_col']:6.2f} {r.controls['delta_lon']:6.2f} "
                  f"{r.controls['delta_ele']:6.2f} {r.attitude['theta_deg']:6.2f} "
                  f"{d['alpha_wing_deg']:7.2f} {d['power_total_kW']:6.0f}")
    bad = [r for r in res if not r.converged]
    for r in bad:
        print(f"tiltrotor trim: {r.message}", file=sys.stderr)
    return EXIT_NO_TRIM if bad else EXIT_OK


def cmd_trim(args) -> int:
    from .xv15 import params, trim
    if args.corridor:
        given = [f"--{n}" for n, v in (("nacelle-deg", args.nacelle_deg), ("airspeed-mps", args.airspeed_mps),
                                       ("elevator-gearing", args.elevator_gearing)) if v is not None]
        if given:
            return _err(f"--corridor trims the paper's corridor points at the default gearing; drop "
                        f"{' and '.join(given)} (or drop --corridor to trim one point)", "trim")
        return cmd_corridor(args)
    try:
        missing = [f"--{n}" for n, v in (("nacelle-deg", args.nacelle_deg),
                                         ("airspeed-mps", args.airspeed_mps)) if v is None]
        if missing:
            raise CliError(f"trim needs {' and '.join(missing)} (e.g. --nacelle-deg 30 "
                           "--airspeed-mps 60; hover: 0 and 0), or --corridor")
        gearing = params.ELEVATOR_GEARING if args.elevator_gearing is None else args.elevator_gearing
        _check_trim_args(args.nacelle_deg, args.airspeed_mps, gearing)
        print(f"trimming: level flight {args.airspeed_mps:g} m/s, nacelle {args.nacelle_deg:g} deg",
              file=sys.stderr)
        res = trim(args.airspeed_mps, args.nacelle_deg, elevator_gearing=gearing)
    except (CliError, ValueError) as exc:
        return _err(str(exc), "trim")
    if args.json:
        print(dumps(res.to_dict(), indent=2))
    else:
        print(res.message)
        print("controls (deg): " + ", ".join(f"{k}={v:.4f}" for k, v in res.controls.items()))
        print(f"attitude: theta={res.attitude['theta_deg']:.4f} deg, phi={res.attitude['phi_deg']:.4f} deg")
        print("state: " + ", ".join(f"{k}={v:.6g}" for k, v in res.state.items()))
        d = res.diagnostics
        print(f"rotor thrust {d['thrust_total_N'] / 1e3:.2f} kN (weight {d['weight_N'] / 1e3:.2f} kN), "
              f"C_T/sigma {d['CT_over_sigma']:.4f}, power {d['power_total_kW']:.0f} kW, "
              f"wing alpha {d['alpha_wing_deg']:.2f} deg")
    if not res.converged:
        print(f"tiltrotor trim: {res.message}", file=sys.stderr)
        return EXIT_NO_TRIM
    return EXIT_OK


def _grid_inputs(plant, base, xname, xs, yname, ys):
    names = plant.input_names
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    pts = np.broadcast_to(base, (X.size, base.size)).copy()
    for name, vals in ((xname, X.ravel()), (yname, Y.ravel())):
        if name == "airspeed":  # scale the body velocity of the trim point (alpha, beta held)
            vb = base[6:9]
            speed = float(np.linalg.norm(vb))
            direction = vb / speed if speed > 0 else np.array([1.0, 0.0, 0.0])
            pts[:, 6:9] = vals[:, None] * direction[None, :]
        else:
            pts[:, names.index(name)] = vals
    return X, Y, pts


def cmd_field(args) -> int:
    from .plant import PlantError
    from .xv15 import XV15Plant, trim
    plant = XV15Plant()
    names = plant.input_names
    try:
        _check_trim_args(args.nacelle_deg, args.airspeed_mps)
        for n in (args.x, args.y):
            if n != "airspeed" and n not in names:
                raise CliError(f"unknown input {n!r}; inputs are airspeed, {', '.join(names)}")
        if args.x == args.y:
            raise CliError("--x and --y must be different inputs")
        if args.output not in plant.output_names:
            raise CliError(f"unknown output {args.output!r}; outputs are {', '.join(plant.output_names)}")
        if not (2 <= args.nx <= 1000 and 2 <= args.ny <= 1000):
            raise CliError(f"--nx and --ny must be within 2..1000, got {args.nx} and {args.ny}")
        args.csv = check_output_file("--csv", args.csv)
        if args.png:
            args.png = check_output_file("--png", args.png)
            if os.path.abspath(args.png) == os.path.abspath(args.csv):
                raise CliError(f"--csv and --png name the same file ({args.csv}); the figure would replace the data")
        for lo, hi, n in ((*args.x_range, args.x), (*args.y_range, args.y)):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise CliError(f"range of {n} must be two finite numbers LO < HI, got {lo} {hi}")
        print(f"trimming at {args.airspeed_mps:g} m/s, nacelle {args.nacelle_deg:g} deg", file=sys.stderr)
        tr = trim(args.airspeed_mps, args.nacelle_deg)
        if not tr.converged:
            raise CliError(f"cannot hold the other inputs at a trim point: {tr.message}")
        xs = np.linspace(args.x_range[0], args.x_range[1], args.nx)
        ys = np.linspace(args.y_range[0], args.y_range[1], args.ny)
        Xg, Yg, pts = _grid_inputs(plant, tr.inputs, args.x, xs, args.y, ys)
        print(f"evaluating {pts.shape[0]} points", file=sys.stderr)
        res = plant.evaluate_batch(pts)
    except (CliError, PlantError) as exc:
        return _err(str(exc), "field")
    k = plant.output_names.index(args.output)
    Z = res.outputs[:, k].reshape(Xg.shape)
    nbad = int((~res.ok).sum())
    if nbad:
        print(f"tiltrotor field: {nbad} point(s) did not converge (NaN in the CSV)", file=sys.stderr)
    try:
        with open(args.csv, "w") as fh:
            fh.write(f"{args.x},{args.y},{args.output},ok\n")
            for xv, yv, zv, okv in zip(Xg.ravel(), Yg.ravel(), Z.ravel(), res.ok):
                fh.write(f"{xv:.10g},{yv:.10g},{zv:.10g},{int(okv)}\n")
        if args.png:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            fig = plt.figure(figsize=(7.5, 5.5))
            ax = fig.add_subplot(projection="3d")
            surf = ax.plot_surface(Xg, Yg, Z, cmap="jet", linewidth=0, antialiased=True)
            fig.colorbar(surf, ax=ax, shrink=0.6, label=args.output)
            ax.set_xlabel(args.x)
            ax.set_ylabel(args.y)
            ax.set_zlabel(args.output)
            ax.set_title(f"XV-15 {args.output} field, nacelle {args.nacelle_deg:g} deg "
                         f"(rest at trim {args.airspeed_mps:g} m/s)")
            fig.tight_layout()
            fig.savefig(args.png, dpi=110)
            plt.close(fig)
    except OSError as exc:
        return _err(f"cannot write output: {exc}", "field")
    summary = {"csv": args.csv, "png": args.png or None, "points": int(Z.size), "failed": nbad,
               "output": args.output, "min": float(np.nanmin(Z)), "max": float(np.nanmax(Z)),
               "trim": tr.to_dict()["controls"]}
    print(dumps(summary))
    return EXIT_OK


def cmd_validate(args) -> int:
    """The validation table (xv15.validation.validate): every published figure beside the
    model's, ratio and within-15 % flag; exit 0 (the table is a report, not a gate)."""
    from .xv15.validation import figure, validate

    if args.png:
        try:
            args.png = check_output_file("--png", args.png)
        except CliError as exc:
            return _err(str(exc), "validate")

    def progress(row):
        if not args.quiet:
            print(f"  {row['quantity']} ({row['condition']}): ratio {row['ratio']:.3f}", file=sys.stderr)

    if not args.quiet:
        print(f"computing the validation table (pilot-level trims; the corridor limits on "
              f"{min(args.workers, 6)} process(es); about a minute)", file=sys.stderr)
    res = validate(callback=progress, workers=args.workers)
    if args.png:
        try:
            from .xv15.validation import curves

            figure(args.png, res, curve_data=curves(quick=args.quick, result=res))
        except OSError as exc:
            return _err(f"cannot write --png {args.png}: {exc}", "validate")
        res["png"] = args.png
    if args.json:
        print(dumps(res, indent=2))
    else:
        print(f"{'ratio':>6} {'15%':>4}  quantity / condition: published -> model")
        for r in res["rows"]:
            print(f"{r['ratio']:6.3f} {'yes' if r['within_15pct'] else 'no':>4}  {r['quantity']} "
                  f"({r['condition']}): {r['published']} -> {r['model']}  [{r['source']}]")
        s = res["summary"]
        print(f"{s['within_15pct']} of {s['rows']} rows within 15 %; beyond 30 %: "
              f"{', '.join(s['beyond_30pct']) or 'none'}")
        for r in res.get("supplementary", []):
            print(f"supplementary (not counted): {r['ratio']:.3f} {'yes' if r['within_15pct'] else 'no'}  "
                  f"{r['quantity']} ({r['condition']}): {r['published']} -> {r['model']}  [{r['source']}]\n"
                  f"  {r['note']}")
    return EXIT_OK


def register(subparsers) -> None:
    """Add ``trim``, ``field`` and ``validate`` to an argparse subparsers object."""
    p = subparsers.add_parser("trim", help="trim the XV-15 for level flight",
                              description="Trim the XV-15 model for level flight.")
    p.add_argument("--nacelle-deg", type=float, help="nacelle angle, 0 helicopter .. 90 airplane")
    p.add_argument("--airspeed-mps", type=float, help="airspeed, m/s")
    p.add_argument("--corridor", action="store_true",
                   help="instead: trim hover and the paper's corridor ranges every 5 m/s")
    p.add_argument("--elevator-gearing", type=float, default=None,
                   help="elevator deg per deg of longitudinal cyclic in trim (default 25/15)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_trim)

    f = subparsers.add_parser("field", help="sample an output of the XV-15 model over two inputs",
                              description="Sample a model output over two inputs, the rest at a trim point "
                                          "(like the paper's Figure 18); writes CSV and PNG.")
    f.add_argument("--nacelle-deg", type=float, default=30.0,
                   help="nacelle angle of the trim point, deg (0 helicopter .. 90 airplane; default 30)")
    f.add_argument("--airspeed-mps", type=float, default=60.0, help="trim airspeed the other inputs are held at")
    f.add_argument("--x", default="airspeed",
                   help="first input, or airspeed (u, v, w scaled at the trim angle of attack; default)")
    f.add_argument("--x-range", type=float, nargs=2, default=(37.9, 79.6), metavar=("LO", "HI"),
                   help="range of the first input in its unit (default 37.9 79.6 m/s, the paper's)")
    f.add_argument("--y", default="delta_lon", help="second input, default delta_lon")
    f.add_argument("--y-range", type=float, nargs=2, default=(-15.0, 15.0), metavar=("LO", "HI"),
                   help="range of the second input in its unit (default -15 15 deg)")
    f.add_argument("--nx", type=int, default=42, help="grid points along the first input, 2..1000 (default 42)")
    f.add_argument("--ny", type=int, default=31, help="grid points along the second input, 2..1000 (default 31)")
    f.add_argument("--output", default="q_dot", help="model output to sample (default q_dot)")
    f.add_argument("--csv", default="field.csv", help="CSV path (default field.csv)")
    f.add_argument("--png", default="field.png", help="PNG path ('' for none)")
    f.set_defaults(func=cmd_field)

    v = subparsers.add_parser("validate", help="the XV-15 model against published XV-15 figures",
                              description="Compute every row of the validation table "
                                          "(reference/xv15-validation.md) with the model as flown "
                                          "(pilot controls, mixer, governor, flaps): published value, "
                                          "model value, ratio, within 15 %.")
    v.add_argument("--json", action="store_true",
                   help="print {rows: [{quantity, condition, published, model, ratio, within_15pct, ...}], summary, "
                        "supplementary} (supplementary: checks the reference table does not list, not counted)")
    v.add_argument("--png", default="", help="also write the figure (corridor, power, pitch control power)")
    v.add_argument("--quick", action="store_true",
                   help="coarser curves for the --png figure (10 m/s steps, 3 nacelle angles): a quick look; "
                        "the table itself is the same")
    v.add_argument("--workers", type=_workers_arg, default=min(6, _cpus()),
                   help="processes for the six corridor limits, most of the time (default: the CPU count, "
                        "at most 6; 1 = this process only); the numbers do not depend on it")
    v.add_argument("--quiet", action="store_true", help="no progress on stderr")
    v.set_defaults(func=cmd_validate)


class ValueParser(argparse.ArgumentParser):
    """An ArgumentParser that reads every argument starting with a minus and a digit as a
    value (``--y-range -1e6 0``, ``--bounds "-2,2;0,1"``), as Python 3.13's argparse does:
    3.10-3.12 take only plain negative numbers, so an exponent or a list was read as an
    unknown option. (No option of the suite's commands looks like a negative number.)
    Subparsers made from it are of the same class."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"-\.?\d")


class _Parser(ValueParser):
    def error(self, message):  # one clear line, exit code 2
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def main(argv=None) -> int:
    parser = _Parser(prog="tiltrotor", description="XV-15 tiltrotor model: trim, field and validate")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    register(sub)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_usage(sys.stderr)
        return EXIT_USAGE
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
