"""Benchmark: full XV-15 model evaluations per second, batched vs a per-point loop.

    PYTHONPATH=src/tilt_model python bench/bench_model.py [--n 10000] [--loop 200] [--workers 2]

Two sets of 10,000 points: "cases" -- the paper's sampling domains (section 4: nacelle
30 deg, u 37.9-79.6 m/s x delta_lon and delta_ele; nacelle 70 deg, u 64-90 m/s x
delta_ele and delta_lon; section 4.3: w, q, delta_lon at u = 59 m/s), everything else
at the corridor trims -- and "envelope", uniform over the plant's whole input box.
The baseline is a plain Python loop calling the same plant one point at a time, over a
random subset (``--loop`` points) and scaled.  Both run in this process, on this
machine; each figure is the best of a few repeats (the batch of 3, the loop of 2).
A second line per set evaluates the same batch on ``--workers`` processes
(``XV15Plant(workers=n)``), which gives the same numbers bit for bit; the last lines
compare both with the model issue's targets (20,000 evaluations/s, 100x the loop).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src", "tilt_model"))

from tilt_model.xv15 import XV15Plant, trim  # noqa: E402


def case_points(plant, n, rng):
    names = plant.input_names
    ix = {k: i for i, k in enumerate(names)}
    t30, t70 = trim(60.0, 30.0).inputs, trim(77.0, 70.0).inputs
    t59 = trim(59.0, 30.0).inputs
    blocks = []
    m = n // 5
    for base, sweeps in [
        (t30, {"u": (37.9, 79.6), "delta_lon": (-15, 15)}),
        (t30, {"delta_ele": (-25, 25), "delta_lon": (-15, 15)}),
        (t70, {"u": (64, 90), "delta_ele": (-25, 25)}),
        (t70, {"delta_ele": (-25, 25), "delta_lon": (-15, 15)}),
        (t59, {"w": (-10, 17), "q": (-3, 3), "delta_lon": (-15, 15)}),
    ]:
        X = np.tile(base, (m, 1))
        for k, (lo, hi) in sweeps.items():
            X[:, ix[k]] = rng.uniform(lo, hi, m)
        blocks.append(X)
    X = np.vstack(blocks)
    if X.shape[0] < n:
        X = np.vstack([X, X[: n - X.shape[0]]])
    return X


def envelope_points(plant, n, rng):
    b = plant.bounds
    return b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((n, b.shape[0]))


def bench(plant, X, n_loop, repeats=3):
    plant.evaluate_batch(X[:300])  # warm-up
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = plant.evaluate_batch(X)
        best = min(best, time.perf_counter() - t0)
    sub = X[np.random.default_rng(7).choice(X.shape[0], n_loop, replace=False)]
    t_loop = np.inf
    for _ in range(2):
        t0 = time.perf_counter()
        for i in range(sub.shape[0]):
            plant.evaluate_batch(sub[i:i + 1])
        t_loop = min(t_loop, (time.perf_counter() - t0) / sub.shape[0] * X.shape[0])
    return X.shape[0] / best, X.shape[0] / t_loop, float(res.ok.mean())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--loop", type=int, default=200)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="processes for the parallel batch line (default: the CPU count)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    plant = XV15Plant()
    rng = np.random.default_rng(2024)
    from tilt_model.xv15 import params as P
    print(f"XV-15 model: K={P.N_AZIMUTH} azimuth x {P.N_RADIAL} radial (Gauss) per rotor, "
          f"inflow tol {P.INFLOW_TOL:g}, max {P.INFLOW_MAX_ITER} passes; {os.cpu_count()} CPU(s), "
          f"chunk {plant.chunk}")
    parallel = XV15Plant(workers=args.workers) if args.workers > 1 else None
    summary = {}
    for label, X in (("cases", case_points(plant, args.n, rng)),
                     ("envelope", envelope_points(plant, args.n, rng))):
        fast, slow, okf = bench(plant, X, args.loop)
        summary[(label, 1)] = (fast, fast / slow)
        print(f"{label:9s} batch of {X.shape[0]}, 1 process: {fast:10.0f} evals/s | per-point loop "
              f"({args.loop} pts, scaled): {slow:8.0f} evals/s | ratio {fast / slow:6.1f}x | "
              f"converged {100 * okf:.1f} %")
        if parallel is not None:
            parallel.evaluate_batch(X[:3000])  # start the pool outside the timing
            best = np.inf
            for _ in range(3):
                t0 = time.perf_counter()
                res = parallel.evaluate_batch(X)
                best = min(best, time.perf_counter() - t0)
            same = np.array_equal(res.outputs, plant.evaluate_batch(X).outputs, equal_nan=True)
            par = X.shape[0] / best
            summary[(label, args.workers)] = (par, par / slow)
            print(f"{label:9s} batch of {X.shape[0]}, {args.workers} processes: {par:7.0f} evals/s | "
                  f"ratio to the per-point loop {par / slow:6.1f}x | x{par / fast:.2f} over 1 process | "
                  f"bit-identical to 1 process: {same}")
    # the targets of the model issue: >= 20,000 evaluations/s and >= 100x the loop
    for n_proc in sorted({k[1] for k in summary}):
        rows = [summary[k] for k in summary if k[1] == n_proc]
        rate, ratio = min(r[0] for r in rows), min(r[1] for r in rows)
        verdict = "met" if rate >= 20_000 and ratio >= 100 else "NOT met"
        print(f"targets (>= 20,000 evals/s and >= 100x the per-point loop on both sets), "
              f"{n_proc} process{'es' if n_proc > 1 else ''}: slowest {rate:.0f} evals/s, "
              f"lowest ratio {ratio:.1f}x -> {verdict}")


if __name__ == "__main__":
    main()
