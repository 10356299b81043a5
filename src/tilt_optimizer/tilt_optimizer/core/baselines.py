"""Baselines at the same N and the same network setting as the optimized pattern.

* random: uniform random patterns, many draws (mean, median, min, max MSE);
* lhs: a Latin hypercube design (``scipy.stats.qmc.LatinHypercube``);
* sobol: a scrambled Sobol design (``scipy.stats.qmc.Sobol``; N need not be a power of 2:
  the first N points of the next power of 2, which is what ``random(N)`` draws);
* pso: the plain PSO of eq. (18) with the same swarm size, generations and schedule, and
  the same final polish (:mod:`~tilt_optimizer.core.polish`) as the optimized pattern.

Every baseline pattern gets the same width selection as the optimized one
(``PatternProblem.score`` / ``errors``); each result says which (``network``:
``width_method`` and the chosen ``spread``) and how much of the test set's variance its
network explains (``test_r2``, :func:`r2`).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.stats import qmc

from .dpsork import pso
from .pattern import PatternProblem
from .polish import polish, polish_report

__all__ = ["random_baseline", "random_draws", "random_summary", "qmc_baseline", "pso_baseline", "polished_score",
           "network_info", "r2", "test_variance", "mse_ratio"]


def mse_ratio(baseline_mse: float, optimized_mse: float) -> float:
    """baseline / optimized MSE: inf where only the optimized one is 0, NaN (null in the
    report, "n/a" in its text) where both are (a constant field: 0/0 is no ratio)."""
    if math.isnan(baseline_mse) or math.isnan(optimized_mse):
        return math.nan
    if optimized_mse > 0:
        return baseline_mse / optimized_mse
    return math.inf if baseline_mse > 0 else math.nan


def test_variance(problem: PatternProblem) -> float:
    """The variance of the field on the independent test set, summed over outputs with the
    problem's output weights (as its MSE is summed)."""
    return float(np.var(problem.test_truth, axis=0) @ problem.output_weights)


def r2(problem: PatternProblem, test_mse: float) -> float:
    """1 - test MSE / test variance (:func:`test_variance`): the share of the field's
    variance on the test set the network explains (1 = all; NaN for a constant field)."""
    var = test_variance(problem)
    return float(1.0 - test_mse / var) if var > 0 else float("nan")


def network_info(score) -> dict:
    """How a reported network's width was chosen: ``width_method`` and ``spread`` (a float,
    one per input for an anisotropic network, or one per neuron for a multi-scale one)."""
    spread = score.spread
    spread = [float(v) for v in spread] if isinstance(spread, (list, tuple, np.ndarray)) else (
        None if spread is None else float(spread))
    return {"width_method": score.width_method, "spread": spread}


def random_baseline(problem: PatternProblem, n_draws: int, rng) -> tuple[dict, object]:
    """``n_draws`` uniformly random patterns, each with the reported networks' width
    selection: their MSE spread and the network of the median draw."""
    particles = random_draws(problem, n_draws, rng)
    mse, test_mse = problem.errors(particles)
    return random_summary(problem, particles, mse, test_mse)


def random_draws(problem: PatternProblem, n_draws: int, rng) -> np.ndarray:
    """The random baseline's patterns (as particles), all drawn first: their errors may then
    be computed in parts (``problem.errors`` of each part gives the same numbers)."""
    if n_draws < 1:
        raise ValueError("the random baseline needs at least one draw")
    return problem.random_patterns(n_draws, rng)


def random_summary(problem: PatternProblem, particles, mse, test_mse) -> tuple[dict, object]:
    """The random baseline's report part and its representative (median-MSE) network."""
    mse, test_mse = np.asarray(mse, dtype=float), np.asarray(test_mse, dtype=float)
    n_draws = len(mse)
    order = np.argsort(mse)
    median_idx = int(order[(len(order) - 1) // 2])
    rep = problem.score(particles[median_idx])
    return {
        "n_draws": int(n_draws),
        "mse_mean": float(np.mean(mse)),
        "mse_median": float(np.median(mse)),
        "mse_min": float(np.min(mse)),
        "mse_max": float(np.max(mse)),
        "mse_all": [float(v) for v in mse],
        "test_mse_mean": float(np.mean(test_mse)),
        "test_mse_median": float(np.median(test_mse)),
        "representative": "the draw with the median grid MSE",
        "representative_mse": rep.mse,
        "representative_test_mse": rep.test_mse,
        "test_r2_median": r2(problem, float(np.median(test_mse))),
        "representative_test_r2": r2(problem, rep.test_mse),
        "network": network_info(rep),
    }, rep


def qmc_baseline(problem: PatternProblem, kind: str, seed) -> tuple[dict, object]:
    d, n = problem.d, problem.n_samples
    if kind == "lhs":
        sampler = qmc.LatinHypercube(d=d, seed=seed)
        unit = sampler.random(n)
    elif kind == "sobol":
        # the first N points of the 2^m-point design: what sampler.random(N) gives, without
        # its warning for an N that is not a power of 2 (and without catch_warnings, which
        # is process-wide and not thread-safe: this runs beside the optimizer's thread)
        sampler = qmc.Sobol(d=d, scramble=True, seed=seed)
        unit = sampler.random_base2(max(0, math.ceil(math.log2(n))))[:n]
    else:
        raise ValueError(f"unknown design {kind!r}")
    pattern = qmc.scale(unit, problem.lower, problem.lower + problem.span)
    sc = problem.score(pattern)
    return {"mse": sc.mse, "test_mse": sc.test_mse, "test_r2": r2(problem, sc.test_mse),
            "network": network_info(sc)}, sc


def pso_baseline(problem: PatternProblem, *, n_particles: int, generations: int, seed,
                 callback=None, polish_evals: int = 0, polish_seed=None) -> tuple[dict, object]:
    """Plain PSO at the same swarm, budget and bounds, and the same final polish as the
    optimized pattern (``polish_evals``, :func:`~tilt_optimizer.core.polish.polish`);
    ``callback(state)`` -> True stops it."""
    res = pso(problem, problem.particle_bounds, n_particles=n_particles, max_generations=generations, seed=seed,
              callback=callback)
    sc, pol = polished_score(problem, res.x, res.fun, evals=polish_evals, popsize=n_particles, seed=polish_seed,
                             stop=None if callback is None else (lambda *_: bool(callback(None))))
    return {"mse": sc.mse, "test_mse": sc.test_mse, "test_r2": r2(problem, sc.test_mse),
            "network": network_info(sc), "elite_mse": [float(v) for v in res.elite_fun],
            "evaluations": int(res.nfev), "polish": pol}, sc


def polished_score(problem: PatternProblem, x, fun: float, *, evals: int, popsize: int, seed,
                   stop=None) -> tuple[object, dict]:
    """The reported network of a swarm's best particle ``x`` (fitness ``fun``) after the
    final polish (:func:`~tilt_optimizer.core.polish.polish`, ``evals`` evaluations): the
    polished particle's score, unless the swarm's own scores at least as well (the
    reported network's width is chosen once more than the fitness's, so a lower fitness
    need not give a lower reported MSE). ``stop(generation, best) -> bool`` ends the polish
    early (a run being cancelled). Returns (score, the report's ``polish`` part, whose
    ``kept`` says which)."""
    pol = polish(problem, problem.particle_bounds, x, start_fun=fun, max_evals=evals, popsize=max(2, popsize),
                 seed=seed, callback=stop)
    sc = problem.score(pol.x)
    kept = "polished" if pol.improved else "swarm"
    if pol.improved:
        swarm = problem.score(x)
        if swarm.mse <= sc.mse:
            sc, kept = swarm, "swarm"
    return sc, dict(polish_report(pol), kept=kept)
