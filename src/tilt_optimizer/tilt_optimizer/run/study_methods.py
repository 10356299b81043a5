"""The optimizer comparison (issue 10, item 5): ``tiltrotor study --methods dpsork,pso,de
--seeds 10 CASE...``.

Every method runs every case at the same settings (the case's N, particles, generations,
width method and fitness; the baselines off) for the seeds ``seed, seed + 1, ...``; a seed
gives each method the same validation and test sets, so the runs pair by seed. Per case
and method: the median validation MSE of the optimized pattern over the seeds, its spread
(quartiles, min and max), the median test MSE, the geometric mean of the per-seed ratio
to DPSORK, and a paired Wilcoxon signed-rank test against DPSORK
(``scipy.stats.wilcoxon``, two-sided, on the per-seed MSEs).
"""
from __future__ import annotations

import sys
import time

import numpy as np
from scipy.stats import wilcoxon

from .runner import run_case
from .settings import METHODS, RunOutput, RunSettings, SettingsError

__all__ = ["run_method_study", "summarize_methods"]


def summarize_methods(runs: dict, reference: str = "dpsork") -> list[dict]:
    """Rows (one per method) from ``runs[method] = [(mse, test_mse), ...]`` in seed order."""
    rows = []
    ref = np.array([m for m, _ in runs[reference]]) if reference in runs else None
    for method, vals in runs.items():
        mse = np.array([m for m, _ in vals])
        test = np.array([t for _, t in vals])
        q1, q3 = np.percentile(mse, [25, 75])
        row = {"method": method, "seeds": int(mse.size), "mse_median": float(np.median(mse)),
               "mse_q1": float(q1), "mse_q3": float(q3), "mse_min": float(mse.min()), "mse_max": float(mse.max()),
               "test_mse_median": float(np.median(test)), "mse": mse.tolist(), "test_mse": test.tolist()}
        if ref is not None and method != reference:
            with np.errstate(divide="ignore", invalid="ignore"):
                row["geomean_ratio_to_" + reference] = float(np.exp(np.mean(np.log(mse / ref))))
            try:
                row["wilcoxon_p"] = float(wilcoxon(mse, ref).pvalue)
            except ValueError as exc:  # every difference zero, or too few seeds
                row["wilcoxon_p"] = 1.0 if np.all(mse == ref) else float("nan")
                row["wilcoxon_note"] = str(exc)
        rows.append(row)
    return rows


def run_method_study(cases, *, methods=METHODS, seeds: int = 10, seed: int = 0, width: str | None = None,
                     generations: int | None = None, particles: int | None = None, quiet: bool = False,
                     stream=None, bounds=None, grid=None) -> dict:
    """Run every case with every method for ``seeds`` seeds; returns ``{"cases": [...]}``,
    per case its settings and :func:`summarize_methods` rows. A line per run goes to
    ``stream`` (default stderr) unless ``quiet``. ``bounds`` / ``grid``: for the
    ``module:function`` plants among the cases, as ``tiltrotor optimize`` takes them."""
    methods = tuple(methods)
    if not methods or len(set(methods)) != len(methods):
        raise SettingsError(f"--methods must name each method once, got {','.join(methods) or 'none'}")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise SettingsError(f"unknown method(s) {', '.join(bad)} in --methods; use {', '.join(METHODS)}")
    if seeds < 1:
        raise SettingsError("--seeds must be at least 1")
    if not cases:
        raise SettingsError("name at least one case to study")
    twice = sorted({c for c in cases if list(cases).count(c) > 1})
    if twice:  # as --methods: a case named twice would run once and leave the progress count short
        raise SettingsError(f"name each case once; named more than once: {', '.join(twice)}")
    # every setting checked before the first run
    spec = {"bounds": bounds, "grid": grid}
    if (bounds is not None or grid is not None) and not any(":" in str(c) for c in cases):
        raise SettingsError("--bounds / --grid are for plants given as module:function; no case here is one")
    plan = {c: {m: [RunSettings.resolve(c, seed=seed + r, method=m, width=width, generations=generations,
                                        particles=particles, baselines=False,
                                        **(spec if ":" in str(c) else {})) for r in range(seeds)]
                for m in methods} for c in cases}
    out = {"methods": list(methods), "seeds": int(seeds), "first_seed": int(seed), "cases": []}
    total, done = len(cases) * len(methods) * seeds, 0
    for case, by_method in plan.items():
        runs = {}
        first = next(iter(by_method.values()))[0]
        for method, settings in by_method.items():
            runs[method] = []
            for s in settings:
                t0 = time.perf_counter()
                r = run_case(s, RunOutput(write=False)).to_dict()
                runs[method].append((r["optimized"]["mse"], r["optimized"]["test_mse"]))
                done += 1
                if not quiet:
                    st = stream if stream is not None else sys.stderr
                    st.write(f"  [{done}/{total}] {first.case.name} {method} seed {s.seed}: MSE "
                             f"{r['optimized']['mse']:.3e} (test {r['optimized']['test_mse']:.3e}) "
                             f"{time.perf_counter() - t0:.1f} s\n")
                    st.flush()
        out["cases"].append({"case": first.case.name, "samples": first.samples, "particles": first.particles,
                             "generations": first.generations, "width": first.width,
                             "polish": first.polish,  # the final CMA-ES budget, the same for every method
                             "rows": summarize_methods(runs)})
    return out
