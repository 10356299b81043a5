"""Benchmark: full DPSORK runs (peaks20, xv15-early) and the fitness evaluation rate.

Prints, in one process:
* the wall time of a full peaks20 optimization (20 particles x 200 generations, Table 1)
  with the default width selection (``--width``, default the suite's default, "joint"),
  including the final width selection of the reported network, the target being under
  2 s on a 2-core machine (issue 10);
* the wall time of a full xv15-early run (DPSORK on the XV-15 model, 9 samples, plus the
  baselines: 30 random draws, LHS, Sobol, PSO), the issue's target being under 15 s;
* fitness evaluations per second of the suite's batched newrb-style training +
  separable grid prediction, beside scipy.interpolate.RBFInterpolator (Gaussian kernel,
  same width, one fit-and-predict per particle on the same validation grid) as the
  baseline, and their ratio (target >= 3). The baseline is exact interpolation (no neuron
  selection), so it is the cheaper algorithm; the ratio measures the batched
  implementation. The fitness is that of ``--width`` (with "joint", one training per
  particle at the spreads the particle carries; with "search", the in-fitness search).

    python bench/bench_optimize.py [--repeats 3] [--width joint|search|rule|multiscale] [--json]
"""
import argparse
import json
import time

import numpy as np
from scipy.interpolate import RBFInterpolator

from tilt_optimizer.experiments.cases import get_case
from tilt_optimizer.core.dpsork import dpsork
from tilt_optimizer.core.pattern import DEFAULT_WIDTH, WIDTH_METHODS, NetworkSettings, PatternProblem
from tilt_surrogate.rbf import spread_to_width


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--width", default=DEFAULT_WIDTH, choices=WIDTH_METHODS)
    ap.add_argument("--blas-threads", type=int, default=1,
                    help="BLAS threads for everything measured, suite and baseline alike (default 1, as a run "
                         "uses: tilt_optimizer.run.runner.blas_threads; 0 = the library's default)")
    args = ap.parse_args()
    import contextlib

    from tilt_optimizer.run.runner import blas_threads

    with blas_threads(args.blas_threads) if args.blas_threads > 0 else contextlib.nullcontext():
        _measure(args)


def _measure(args):
    case = get_case("peaks20")
    prob = PatternProblem(case.plant(), case.n_samples, case.grid_shape,
                          network=NetworkSettings.rule(case.n_samples, 2, width=args.width))

    runs = []
    for r in range(args.repeats):
        t0 = time.perf_counter()
        res = dpsork(prob, prob.particle_bounds, n_particles=20, max_generations=200, seed=r)
        final = prob.score(res.x)
        runs.append(time.perf_counter() - t0)
    full_run_s = float(np.median(runs))

    from tilt_optimizer.run.runner import run_case
    from tilt_optimizer.run.settings import RunOutput, RunSettings

    xv = []
    for r in range(max(1, args.repeats - 1)):
        t0 = time.perf_counter()
        rep = run_case(RunSettings.resolve("xv15-early", seed=r), RunOutput(write=False)).to_dict()
        xv.append((time.perf_counter() - t0, rep["wall_s"]))
    xv_total_s = float(np.median([a for a, _ in xv]))
    xv_opt_s = float(np.median([b for _, b in xv]))

    # the rates: 50 generations of 20 particles for the suite, 10 of them (200 fit +
    # predict) for the baseline, interleaved ``--repeats`` times; the ratio is the median of
    # the repeats' ratios (a short window on a shared machine is noisy)
    rng = np.random.default_rng(0)
    gens = 50
    particles = [prob.random_patterns(20, rng) for _ in range(gens)]
    eps = 1.0 / spread_to_width(prob.network.spread) / np.sqrt(2.0)  # exp(-(eps r)^2) = eq. (16)
    Zgrid = (prob.grid - prob.lower) / prob.span
    rates = []
    for _ in range(max(1, args.repeats)):
        t0 = time.perf_counter()
        for X in particles:
            prob.fitness(X)
        ours = gens * 20 / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        n_base = 0
        for X in particles[:10]:
            pats = prob.patterns(X)  # the baseline at the rule width (the particles carry 0 = rule)
            Y = prob.plant.evaluate(pats.reshape(-1, 2)).reshape(20, -1, 1)
            for p in range(20):
                Z = (pats[p] - prob.lower) / prob.span
                interp = RBFInterpolator(Z, Y[p], kernel="gaussian", epsilon=eps, degree=0)
                pred = interp(Zgrid)
                np.mean((pred - prob.grid_truth) ** 2)
                n_base += 1
        base = n_base / (time.perf_counter() - t0)
        rates.append((ours, base, ours / base))
    ours, base, ratio = (float(np.median([r[i] for r in rates])) for i in range(3))

    out = {"width": args.width, "blas_threads": args.blas_threads, "full_peaks20_run_s": full_run_s, "full_run_target_s": 2.0,
           "final_mse_last_run": float(final.mse), "final_spread_last_run": final.spread,
           "xv15_early_full_run_s": xv_total_s, "xv15_early_optimizer_s": xv_opt_s, "xv15_early_target_s": 15.0,
           "fitness_per_s": ours, "baseline_rbfinterpolator_fitness_per_s": base, "speedup": ratio,
           "speedup_each_repeat": [r[2] for r in rates]}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"full peaks20 run (20 x 200, width {args.width}, median of {args.repeats}): {full_run_s:.2f} s  "
              f"(target <= 2 s; last run's MSE {final.mse:.3g})")
        print(f"full xv15-early run with baselines (run_case defaults) (median of {len(xv)}): {xv_total_s:.2f} s, of which DPSORK "
              f"{xv_opt_s:.2f} s  (target < 15 s)")
        print(f"fitness evaluations/s, suite (batched OLS + separable grid): {ours:8.0f}")
        print(f"fitness evaluations/s, scipy RBFInterpolator per particle:   {base:8.0f}")
        print(f"ratio suite / baseline: {ratio:.1f}x, median of {len(rates)} "
              f"({', '.join(f'{r[2]:.2f}' for r in rates)})  (target >= 3)")


if __name__ == "__main__":
    main()
