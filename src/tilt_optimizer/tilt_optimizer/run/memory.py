"""How much memory a run needs, estimated from its sizes before anything is allocated, so
settings that cannot fit (``--samples 1000000000``) are refused at once with the figure.

The estimate follows the arrays the run holds at its peak (8-byte floats throughout):

* one generation of Q networks trained at once (``tilt_surrogate.rbf.fit_batch``, OLS):
  the design matrix, the centred candidates (transposed), Q, the chosen columns and the
  final triangular system are each ``Q x N x N`` (about 7 such arrays at the peak, with
  the temporaries);
* their prediction on the validation grid of G points (``predict_grid_batch``): the
  result, the error and its square, each ``Q x G x k``, and the separable product
  ``Q x M x (G / G_0) x k``;
* the random baseline (Q = random draws) also predicts on the T-point test set:
  ``Q x T x M`` distances and basis values (about 4 such arrays);
* what the run keeps: the grid and test set, the swarm (about 16 ``P x N d`` arrays in
  the RK4 step of eq. 20) and the elite history (``generations x N d``, twice);
* the plant's working memory for its largest batch (the grid, the test set or a
  generation's P N points), at :data:`PLANT_BYTES_PER_POINT`.

Q is the larger of the particles and the random draws. Width selection (``width``,
``tilt_optimizer.core.pattern``) multiplies the networks trained at once: the final
selection of the reported networks trains 34 candidates per pattern (the quarter-octave
search plus the carried widths; 1 for rule), and for the multi-scale methods also their
multi-scale candidates (1 for multiscale, 10 for joint-multiscale and adaptive), each
with a dictionary of 9N (multiscale) or 4N (joint-multiscale, adaptive) candidate neurons
instead of N; the in-fitness search trains 9 per particle. The estimate is an upper bound of
the measured peak (tracemalloc) within a small factor; tests/test_cli_defects.py measures
it.
"""
from __future__ import annotations

import math
import os

__all__ = ["estimate_run_bytes", "available_bytes", "format_bytes"]

_F = 8  # bytes per float64
#: working memory of the plant per point of one batch (tracemalloc peak of evaluate_batch
#: on 1000 and 4000 points: 5.8-11.9 kB for the XV-15 slices, 29-53 B for peaks and Van der Pol)
PLANT_BYTES_PER_POINT = 8192


def estimate_run_bytes(*, samples: int, particles: int, input_dim: int, output_dim: int, grid_shape,
                       generations: int = 1, random_draws: int = 0, max_neurons: int | None = None,
                       n_test: int = 1000, width: str = "rule") -> float:
    """Estimated peak bytes of one run (a float: the sizes may be far beyond any machine)."""
    N, P, d, k = float(samples), float(particles), float(input_dim), float(max(1, output_dim))
    M = float(samples if max_neurons is None else min(max_neurons, samples))
    G = float(math.prod(int(g) for g in grid_shape)) if len(grid_shape) else 1.0
    G0 = float(int(grid_shape[0])) if len(grid_shape) else 1.0
    T = float(n_test)

    final = 1 if width == "rule" else 34  # joint-width candidates of the final selection
    final_ms = {"multiscale": 1, "joint-multiscale": 10, "adaptive": 10}.get(width, 0)  # multi-scale ones
    in_fitness = 9 if width == "search" else 1
    dictionary = {"multiscale": 9, "joint-multiscale": 4, "adaptive": 4}.get(width, 1)

    def fit(Q, dictionary=dictionary):
        return 7 * Q * N * N * dictionary + 4 * Q * N * (d + k)

    def final_fit(Q):  # the reported networks' selection (pattern._train, final)
        return max(fit(Q * final, 1), fit(Q * final_ms) if final_ms else 0.0)

    def grid(Q):
        return 3 * Q * G * k + 2 * Q * M * (G / G0) * k

    def test(Q):
        return 4 * Q * T * M + 2 * Q * T * k

    swarm = max(fit(P * in_fitness), grid(P * in_fitness), final_fit(1))
    draws = (max(final_fit(random_draws), grid(random_draws * final), test(random_draws)) if random_draws
             else 0.0)
    kept = G * (2 * d + 2 * k) + T * (d + k) + 16 * P * N * d + 2 * float(generations) * N * d + 16 * generations
    plant = PLANT_BYTES_PER_POINT * max(G, T, P * N, random_draws * N)
    return _F * (kept + max(swarm, draws)) + plant


def _read_int(path: str) -> int | None:
    try:
        with open(path) as fh:
            return int(fh.read().split()[0])
    except (OSError, ValueError, IndexError):  # absent, or "max" (no limit)
        return None


def available_bytes() -> int | None:
    """Memory this process may still use: MemAvailable of /proc/meminfo (else the physical
    memory), or less where a cgroup (v2 ``memory.max``, v1 ``memory.limit_in_bytes``) caps
    it; None where nothing can be read."""
    have = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    have = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    if have is None:
        try:
            have = int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            pass
    for limit_file, usage_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                   ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                    "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        limit = _read_int(limit_file)
        if limit is not None and limit < 1 << 60:  # v1 writes ~2^63 for "no limit"
            left = max(0, limit - (_read_int(usage_file) or 0))
            have = left if have is None else min(have, left)
            break
    return have


def format_bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"
