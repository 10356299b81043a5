"""What the ``tiltrotor`` commands share: argument types, the summary of a run, and the
guard that turns an error into one line naming the problem with exit status 2
(``TILTROTOR_DEBUG=1`` shows the traceback instead)."""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys

EXIT_USAGE = 2


#: the choices of --width and --method (the same as tilt_optimizer.core.pattern.WIDTH_METHODS
#: and run.settings.METHODS, checked by tests/test_wiring.py; kept here so --help needs no numpy)
WIDTH_METHODS = ("joint", "search", "rule", "multiscale", "joint-multiscale", "adaptive")
METHODS = ("dpsork", "pso", "de")


def one_line_error(prog: str, exc: BaseException) -> int:
    """Print ``prog: error: <first line of exc>`` to stderr; return the exit status (2)."""
    if os.environ.get("TILTROTOR_DEBUG"):
        raise exc
    text = str(exc).strip()
    msg = text.splitlines()[0] if text else type(exc).__name__
    kind = "" if isinstance(exc, (ValueError, RuntimeError, OSError, LookupError)) else f"{type(exc).__name__}: "
    sys.stderr.write(f"{prog}: error: {kind}{msg}\n")
    return EXIT_USAGE


def positive(name, high=None, *, low=1):
    """An argparse type: a whole number from ``low`` (1) to ``high`` (where given)."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"{name} must be at least {low}, got {v}")
        if high is not None and v > high:
            raise argparse.ArgumentTypeError(f"{name} must be at most {high}, got {v}")
        return v
    return parse


#: seeds are uint32 (the RunCase service and OptimizerProgress carry them as such), so every
#: command takes the same range and a run can always be repeated through the nodes
SEED_MAX = 2**32 - 1


def seed_type(name="--seed"):
    """An argparse type: a seed, a whole number 0 .. 2**32 - 1."""
    return positive(name, SEED_MAX, low=0)


def finite_float(name, low=None, high=None, *, low_open=True, shown=None):
    """An argparse type: a finite number (no nan, inf) within ``(low, high]`` (``[low, high]``
    with ``low_open=False``); either limit may be None. ``shown``: the range the refusal
    names, where a later check narrows it (e.g. "(0, 100]")."""
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number, got {text!r}")
        if low is not None and (v <= low if low_open else v < low) or high is not None and v > high:
            lo = "-inf" if low is None else f"{low:g}"
            hi = "inf" if high is None else f"{high:g}"
            if shown:
                rng = f"in {shown}"
            elif high is None:
                rng = f"{'>' if low_open else '>='} {lo}"
            elif low is None:
                rng = f"<= {hi}"
            else:
                rng = f"in {'(' if low_open else '['}{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"{name} must be {rng}, got {v:g}")
        return v
    return parse


def int_list(name):
    def parse(text):
        try:
            vals = [int(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be comma-separated whole numbers, got {text!r}") from None
        if not vals or min(vals) < 1:
            raise argparse.ArgumentTypeError(f"{name} needs positive whole numbers, got {text!r}")
        return vals
    return parse


def folder_name(name="--out"):
    """A folder option: a name, not an empty one (``--out ''`` wrote into the default
    folder, as if the option were not given)."""
    def parse(text):
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{name} needs a folder name, got an empty one")
        return text
    return parse


def g(v, fmt=".3e") -> str:
    """A number for the summary; "n/a" where the report holds null (NaN: no value)."""
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def summary_line(report: dict) -> str:
    b = report.get("baselines", {})
    o = report["optimized"]
    net = report.get("network", {})
    head = f"{report['case']}: N={report['samples']} seed={report['seed']}"
    if report.get("method"):
        head += f" optimizer {report['method']}"
    if net.get("width_method"):
        head += f" width {net['width_method']}"
    parts = [head, f"optimized MSE {g(o['mse'])} (test {g(o['test_mse'])}"
                   + (f", test R^2 {g(o['test_r2'], '.5f')})" if o.get("test_r2") is not None else ")")]
    if b:
        parts.append(f"random mean {g(b['random']['mse_mean'])} / median {g(b['random']['mse_median'])}")
        parts.append(f"LHS {g(b['lhs']['mse'])}  Sobol {g(b['sobol']['mse'])}  PSO {g(b['pso']['mse'])}")
        def times(v):  # a ratio, "n/a" where there is none (0/0: a constant field)
            text = g(v, ".1f")
            return text if text == "n/a" else text + "x"

        parts.append(f"random mean / optimized = {times(report.get('ratio_random_mean_to_optimized'))} on the "
                     f"grid; random median / optimized = "
                     f"{times(report.get('ratio_random_median_to_optimized_test'))} on the independent test set")
    if report.get("optimized_with_spread"):
        w = report["optimized_with_spread"]
        parts.append(f"with the spread optimized too: MSE {g(w['mse'])} (test {g(w['test_mse'])}), "
                     f"spread {g(w['spread'], '.4g')} (rule {g(w['rule_spread'], '.4g')})")
    parts.append(f"optimizer {g(report['wall_s'], '.2f')} s, {report['evaluations']} fitness evaluations"
                 + (f" (resumed from generation {report['resumed_from_generation']})"
                    if report.get("resumed_from_generation") else ""))
    if report.get("time_response"):
        for lab, rms in report["time_response"]["rms_error"].items():
            parts.append(f"time response RMS error, {lab}: " + ", ".join(f"{k} {g(v, '.3g')}" for k, v in rms.items()))
    parts.append(f"run folder: {report['run_dir']}")
    return "\n".join(parts)


@contextlib.contextmanager
def native_stdout_to_stderr():
    """While the ROS work runs, file descriptor 1 is stderr: native libraries write there
    (Fast DDS logs its transport errors to std::cout, e.g. when /dev/shm is too small), and
    ``--json`` output on stdout stays one JSON document. Restored on exit; Python's own
    ``print`` inside goes to stderr too."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1 (embedded): nothing to protect
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
