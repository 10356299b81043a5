"""The parameter study of the paper's section 3.2.2 (Figures 9 and 10).

First the particle number is fixed at 20 and N varies; then N is fixed at 40 and the
particle number varies. Every setting is repeated (the paper: 30 times) with seeds
``seed, seed + 1, ...``; the figures show the mean elite convergence per setting (left)
and the mean, minimum and maximum of the final elite MSE (right).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from tilt_msgs_py.jsonutil import dumps

from tilt_optimizer.experiments.cases import get_case
from tilt_optimizer.core.dpsork import dpsork
from .runner import DEFAULT_STEP, make_problem, prepare_run_dir
from .settings import RunSettings

__all__ = ["run_study"]


def _runs(case, n_samples, n_particles, repeats, generations, seed, step, quiet, label):
    # the paper's study: the rule's widths (no width selection, no polish), with the case's
    # output weights and validation set, so its MSE is the one tiltrotor optimize reports
    # with --width rule --polish 0
    plant = case.plant()
    net, problem = make_problem(case, plant, n_samples, "rule")
    curves = []
    t0 = time.perf_counter()
    for r in range(repeats):
        res = dpsork(problem, problem.particle_bounds, n_particles=n_particles, max_generations=generations,
                     step=step, seed=np.random.SeedSequence(seed + r).spawn(5)[0])
        curves.append(res.elite_fun)
    curves = np.array(curves)
    final = curves[:, -1]
    if not quiet:
        sys.stderr.write(f"  {label}: final elite MSE mean {final.mean():.3e} over {repeats} runs "
                         f"({time.perf_counter() - t0:.1f} s)\n")
    return {"repeats": repeats, "final_mean": float(final.mean()), "final_min": float(final.min()),
            "final_max": float(final.max()), "mean_curve": curves.mean(axis=0).tolist(),
            "spread": net.spread, "max_neurons": net.max_neurons}


def _figure(path: Path, rows, what: str, case_name: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for row in rows:
        a.semilogy(np.arange(1, len(row["mean_curve"]) + 1), row["mean_curve"], label=f"{what} {row['value']}")
    a.set_xlabel("generation")
    a.set_ylabel("mean elite MSE")
    a.legend(fontsize=8)
    vals = [r["value"] for r in rows]
    mean = np.array([r["final_mean"] for r in rows])
    lo = mean - np.array([r["final_min"] for r in rows])
    hi = np.array([r["final_max"] for r in rows]) - mean
    b.errorbar(vals, mean, yerr=[lo, hi], fmt="D", capsize=4)
    b.set_yscale("log")
    b.set_xlabel(what)
    b.set_ylabel("final elite MSE (mean, min-max)")
    fig.suptitle(f"{case_name}: elite convergence against {what} ({rows[0]['repeats']} runs each)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run_study(*, case="peaks20", samples=(10, 20, 40, 80), particles=(5, 10, 20, 40), repeats=3,
              generations=200, seed=0, out_dir=None, force=False, quiet=False, step=DEFAULT_STEP,
              fixed_particles=20, fixed_samples=None) -> dict:
    c = get_case(case)
    fixed_samples = fixed_samples or c.n_samples
    if repeats < 1:
        raise ValueError("--repeats must be at least 1")
    # every setting of the study checked (step, N, memory) before its folder exists
    for n, p in [(n, fixed_particles) for n in samples] + [(fixed_samples, p) for p in particles]:
        RunSettings(case=c, samples=int(n), particles=int(p), generations=int(generations), rk4_step=float(step),
                    baselines=False).check(len(c.grid_shape))
    run_dir = prepare_run_dir(out_dir or Path("runs") / f"study_{c.name}_{time.strftime('%Y%m%d-%H%M%S')}",
                              force=force, command="tiltrotor study", what="study folder", resumable=False)
    result = {"case": c.name, "width": "rule", "polish": 0, "generations": generations, "seed": seed,
              "rk4_step": step,
              "fixed_particles": fixed_particles, "fixed_samples": fixed_samples, "samples": [], "particles": []}
    for n in samples:
        row = _runs(c, n, fixed_particles, repeats, generations, seed, step, quiet, f"N = {n}")
        result["samples"].append(dict(row, value=int(n)))
    for p in particles:
        row = _runs(c, fixed_samples, p, repeats, generations, seed, step, quiet, f"{p} particles")
        result["particles"].append(dict(row, value=int(p)))
    _figure(run_dir / "study_samples.png", result["samples"], "samples N", c.name)
    _figure(run_dir / "study_particles.png", result["particles"], "particles", c.name)
    result["figures"] = ["study_samples.png", "study_particles.png"]
    result["run_dir"] = str(run_dir)
    with open(run_dir / "study.json", "w") as fh:
        fh.write(dumps(result, indent=1))
    return result
