"""The sample-pattern problem, paper eq. (17).

    minimize  f_MSE[A_sNN(D)],   D = {(x_n, F(x_n))}_{n=1..N},  x_min <= x_n <= x_max   (17)

A particle is a whole set of N sample points in the d-dimensional domain (a vector of
N*d numbers). Its fitness is the mean squared error of the RBF network trained on those
samples (A_sNN: :func:`tilt_surrogate.rbf.fit_batch`), measured on a dense validation
grid whose true values are computed once. With several outputs the MSE is the sum over
outputs of each output's MSE, as the paper does for Van der Pol (section 3.2.3).

One generation of P particles costs one plant call for all P*N sample points, P network
trainings done as stacked array operations, and one separable prediction on the grid.

Width selection (``NetworkSettings.width``; docs/method.md has the study that chose the
default):

* ``"joint"`` (default): the swarm carries log2(spread / rule spread) in [-3, 5] (1/8x to
  32x the rule) as more particle coordinates -- one per input with ``anisotropic`` (the
  default), else one -- so the fitness costs one training per particle; every reported
  network (the optimized one and every baseline pattern) then gets the final selection
  below on its own samples, with the carried spreads as one more candidate.
* Final selection (every reported network, whatever the method): the ``"search"``
  selection below at a quarter-octave resolution, then (``anisotropic``) coordinate
  descent: rounds of a line search over each input's factor in turn (+-2 octaves at a
  quarter octave, then +-0.5 octave at an eighth, around the best so far), again for the
  patterns the last round lowered by ``FINE_MIN_GAIN``, at most ``FINE_ROUNDS``; then a
  +-1/8 octave sweep at 1/32 (``FINE_POLISH``).
* ``"search"``: inside every fitness, each particle's spread is chosen by a bounded search
  on log-spread over the same range: a coarse candidate set (one octave apart) trained and
  validated in one stacked pass for all particles, then two refinement passes at half the
  step around each particle's best. The reported networks use the same search, four times
  finer.
* ``"rule"``: the fixed spread N^(-1/d) (or the case's), the paper-exact comparison.
* ``"multiscale"``: OLS forward selection over a dictionary of every sample at the spreads
  ``spread_factors`` x the rule (one width per neuron). With it, "joint-multiscale" and
  "adaptive", a reported network is the better (validation MSE) of the multi-scale one and
  the joint final selection, for every pattern alike ("multiscale/joint" etc. where the
  latter won).

The settings (``NetworkSettings``, the width methods, the final selection's constants) are
in :mod:`tilt_optimizer.core.network_settings`, re-exported here.

Validation set: the tensor grid of the case where it is small, else (``validation="auto"``
and more than ``n_validation`` grid points, or ``validation="sobol"``) a fixed scrambled
Sobol set of ``n_validation`` points (``scipy.stats.qmc.Sobol``), so the cost grows
linearly with d. The grid path uses the Gaussian's separability.
"""
from __future__ import annotations

import copy
import warnings
from dataclasses import dataclass, replace

import numpy as np
from scipy.stats import qmc

from tilt_model.plant import Plant, PlantError
from tilt_surrogate.batch import merge_fits, put_fits
from tilt_surrogate.rbf import RBFNetwork, fit_batch, predict_batch, predict_grid_batch

from .network_settings import (  # noqa: F401 - re-exported: the settings belong to this problem
    CARRIED,
    DEFAULT_SPREAD_FACTORS,
    DEFAULT_WIDTH,
    FINE_MIN_GAIN,
    FINE_POLISH,
    FINE_ROUNDS,
    FINE_SWEEPS,
    JOINT_SPREAD_FACTORS,
    MULTI_SCALE,
    WIDTH_METHODS,
    NetworkSettings,
)

__all__ = ["NetworkSettings", "PatternProblem", "PatternScore", "WIDTH_METHODS", "DEFAULT_WIDTH"]


@dataclass
class PatternScore:
    """A pattern's samples, its network and its errors.

    ``grid_prediction`` is on the validation points (``PatternProblem.grid``: the tensor
    grid, or the Sobol set). ``width_method`` and ``spread`` say how the width was chosen
    and which spread (a list, one per neuron, for a multi-scale network).
    """

    pattern: np.ndarray  # (N, d) physical units
    targets: np.ndarray  # (N, k)
    network: RBFNetwork
    mse: float  # on the validation grid, summed over outputs
    test_mse: float  # on the independent random test set
    grid_prediction: np.ndarray  # (G, k)
    mse_per_output: list | None = None  # plain grid MSE of each output (unweighted)
    width_method: str = "rule"
    spread: float | list | None = None


class PatternProblem:
    """Eq. (17) for one plant, sample count and network setting.

    Parameters
    ----------
    plant : Plant
        The field (in-process or a ROS model client); its input bounds are the domain.
    n_samples : int
        N, the training-set size.
    grid_shape : sequence of int
        Points per input of the validation grid (a tensor grid over the bounds).
    network : NetworkSettings, optional
        Default: :meth:`NetworkSettings.rule` with ``width=DEFAULT_WIDTH`` ("joint": the
        particle then carries spread coordinates after the N*d sample coordinates; use
        :meth:`split` / :meth:`patterns` to get the pattern of a particle).
    n_test : int
        Size of the independent uniform-random test set.
    test_seed : int
        Seed of the test set (independent of the optimizer's seed).
    optimize_spread : bool
        Let the optimizer choose the spread too: a particle gets one more coordinate,
        log2(spread / rule spread) in [-2, 2] (the older extra option; with
        ``network.width="joint"`` the coordinate is always there, over its spread_range).
    output_weights : None, "variance" or (k,) array
        Weights of the outputs in the summed MSE. None: 1 for every output (the paper's
        plain sum). "variance": 1 / (variance of that output on the validation set), so
        outputs in different units (m/s^2 and rad/s^2) count alike.
    validation : {"auto", "grid", "sobol"}
        Where the fitness is measured: the tensor grid ``grid_shape``, or a scrambled Sobol
        set of ``n_validation`` points. "auto": the grid unless it has more than
        ``n_validation`` points.
    n_validation : int
        Size of the Sobol validation set.
    validation_seed : int
        Seed of the Sobol set's scrambling (fixed, so every method sees the same set).
    """

    def __init__(self, plant: Plant, n_samples: int, grid_shape, *, network: NetworkSettings | None = None,
                 n_test: int = 1000, test_seed: int = 20240531, output_weights=None,
                 optimize_spread: bool = False, validation: str = "auto", n_validation: int = 4096,
                 validation_seed: int = 20241215):
        self.plant = plant
        self.bounds = plant.bounds
        self.d = plant.input_dim
        self.k = plant.output_dim
        if not np.all(np.isfinite(self.bounds)):
            raise PlantError(f"plant {plant.name!r} needs finite bounds on every input for a sample pattern")
        if n_samples < self.d + 1:
            raise ValueError(
                f"N = {n_samples} samples is too few for {self.d} inputs: need at least {self.d + 1}"
            )
        self.n_samples = int(n_samples)
        grid_shape = tuple(int(g) for g in grid_shape)
        if len(grid_shape) != self.d or min(grid_shape) < 2:
            raise ValueError(f"grid_shape must give at least 2 points for each of the {self.d} inputs")
        self.grid_shape = grid_shape
        self.network = network or NetworkSettings.rule(self.n_samples, self.d, width=DEFAULT_WIDTH)
        if not 1 <= self.network.max_neurons <= self.n_samples:
            raise ValueError(f"max_neurons {self.network.max_neurons} must be within 1..{self.n_samples}")
        self.width_method = self.network.width
        carried = self.width_method in CARRIED
        self.optimize_spread = bool(optimize_spread) or carried
        self._log2_range = self.network.log2_range if carried else self.SPREAD_LOG2_RANGE
        #: spread coordinates per particle: one per input for joint + anisotropic, else one
        self.n_spread_coords = (0 if not self.optimize_spread else
                                self.d if (carried and self.network.anisotropic) else 1)
        #: "adaptive": one more coordinate in [0, 1], single-scale below 0.5, multi-scale above
        self.n_mode_coords = 1 if self.width_method == "adaptive" else 0
        if validation not in ("auto", "grid", "sobol"):
            raise ValueError(f"validation must be 'auto', 'grid' or 'sobol', got {validation!r}")
        if int(n_validation) < 2:
            raise ValueError("n_validation must be at least 2")
        n_grid = int(np.prod(grid_shape))
        self.validation = ("sobol" if validation == "sobol" or (validation == "auto" and n_grid > n_validation)
                           else "grid")
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        self.lower, self.span = lo, hi - lo
        self.grid_axes = [np.linspace(lo[i], hi[i], grid_shape[i]) for i in range(self.d)]
        self.grid_axes_unit = [np.linspace(0.0, 1.0, grid_shape[i]) for i in range(self.d)]
        # Validation set: computed once (eq. 17's f_MSE is measured here).
        if self.validation == "grid":
            mesh = np.meshgrid(*self.grid_axes_unit, indexing="ij")
            self.grid_unit = np.stack([m.ravel() for m in mesh], axis=1)
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # n need not be a power of 2
                self.grid_unit = qmc.Sobol(d=self.d, scramble=True, seed=validation_seed).random(int(n_validation))
        self.grid = lo + self.grid_unit * self.span
        if self.validation == "grid":  # exact ends, as before
            mesh = np.meshgrid(*self.grid_axes, indexing="ij")
            self.grid = np.stack([m.ravel() for m in mesh], axis=1)
        self.grid_truth = plant.evaluate(self.grid)
        if output_weights is None:
            self.output_weights = np.ones(self.k)
        elif isinstance(output_weights, str) and output_weights == "variance":
            var = self.grid_truth.var(axis=0)
            if np.any(var <= 0):
                raise ValueError("an output is constant on the validation grid: cannot weight by its variance")
            self.output_weights = 1.0 / var
        else:
            self.output_weights = np.asarray(output_weights, dtype=float).reshape(self.k)
        # Independent random test set the optimizer never sees.
        rng = np.random.default_rng(test_seed)
        self.test_points = lo + rng.uniform(size=(n_test, self.d)) * self.span
        self.test_truth = plant.evaluate(self.test_points)
        self.n_fitness = 0
        self.n_plant_points = self.grid.shape[0] + n_test
        self.n_plant_calls = 2
        self.n_failed_samples = 0

    # -- particles <-> patterns -------------------------------------------------------
    #: with ``optimize_spread`` (width "rule"), the extra coordinate's range, log2(spread / rule)
    SPREAD_LOG2_RANGE = (-2.0, 2.0)

    @property
    def dimension(self) -> int:
        return self.n_samples * self.d + self.n_spread_coords + self.n_mode_coords

    @property
    def particle_bounds(self) -> np.ndarray:
        """Bounds of a particle: the domain repeated for each of the N samples (and, with a
        spread coordinate, its log2 factor's range)."""
        b = np.tile(self.bounds, (self.n_samples, 1))
        return np.vstack([b] + [[self._log2_range]] * self.n_spread_coords + [[(0.0, 1.0)]] * self.n_mode_coords)

    def split(self, particles) -> tuple[np.ndarray, np.ndarray | None]:
        """``(P, D)`` particles -> ``(P, N, d)`` patterns and the carried spreads: ``(P,)``
        (one coordinate) or ``(P, d)`` per input (joint, anisotropic); None without spread
        coordinates. A bare pattern (``N*d`` numbers) is accepted too."""
        X = np.asarray(particles, dtype=float)
        X = X.reshape(1, -1) if X.ndim == 1 else X
        n = self.n_samples * self.d
        if X.shape[1] not in (self.dimension, n):
            raise ValueError(f"a particle has {self.dimension} coordinates, got {X.shape[1]}")
        spreads = None
        if self.n_spread_coords and X.shape[1] == self.dimension:
            spreads = self.network.spread * 2.0 ** X[:, n:n + self.n_spread_coords]
            spreads = spreads[:, 0] if self.n_spread_coords == 1 else spreads
        return X[:, :n].reshape(X.shape[0], self.n_samples, self.d), spreads

    def modes(self, particles) -> np.ndarray | None:
        """"adaptive": True where a particle asks for the multi-scale network; else None."""
        X = np.asarray(particles, dtype=float)
        X = X.reshape(1, -1) if X.ndim == 1 else X
        if not self.n_mode_coords or X.shape[1] != self.dimension:
            return None
        return X[:, -1] >= 0.5

    def patterns(self, particles) -> np.ndarray:
        """``(P, D)`` particles -> ``(P, N, d)`` patterns."""
        return self.split(particles)[0]

    # -- training and validation ------------------------------------------------------
    def _samples(self, patterns: np.ndarray):
        """One plant call for all samples: targets ``(P, N, k)`` and which patterns are whole."""
        P = patterns.shape[0]
        res = self.plant.evaluate_batch(patterns.reshape(-1, self.d))
        self.n_plant_calls += 1
        self.n_plant_points += P * self.n_samples
        Y = res.outputs.reshape(P, self.n_samples, self.k)
        ok = res.ok.reshape(P, self.n_samples).all(axis=1)
        self.n_failed_samples += int((~res.ok).sum())
        return np.where(ok[:, None, None], Y, 0.0), ok

    def _fit(self, Z, Y, spreads, multiscale=False, input_scale=None):
        net = self.network
        factors = None
        if multiscale:
            factors = JOINT_SPREAD_FACTORS if self.width_method == "joint-multiscale" else net.spread_factors
        return fit_batch(Z, Y, spread=spreads, max_neurons=net.max_neurons, mse_goal=net.mse_goal,
                         method=net.method, spread_factors=factors, input_scale=input_scale)

    def _ms_fit(self, Z, Y, spreads, input_scale=None):
        """A multi-scale fit with the dictionary relative to the carried widths."""
        net = self.network
        return fit_batch(Z, Y, spread=spreads, max_neurons=net.max_neurons, mse_goal=net.mse_goal,
                         method=net.method, spread_factors=JOINT_SPREAD_FACTORS, input_scale=input_scale)

    def _predict_validation(self, fit):
        if self.validation == "grid":
            return predict_grid_batch(fit, self.grid_axes_unit)
        return predict_batch(fit, self.grid_unit)

    def _validation_mse(self, fit) -> np.ndarray:
        """Weighted validation MSE of every network of ``fit``, in chunks that bound memory."""
        P, M = fit.active.shape
        G = self.grid.shape[0]
        per = max(1, int(4_000_000 // max(1, G * (M if self.validation == "sobol" else 1))))
        out = np.empty(P)
        for a in range(0, P, per):
            idx = np.arange(a, min(P, a + per))
            err = self._predict_validation(fit if idx.size == P else fit.take(idx))
            err -= self.grid_truth[None]
            np.square(err, out=err)
            out[idx] = (np.add.reduce(err, axis=1) @ self.output_weights) / G
        return out

    def _fit_logs(self, Z, Y, L, ms=None):
        """Networks for every candidate: ``L[P, K, d]`` log2 factors on the rule spread per
        input; returns the stacked fit (P*K networks) and validation MSEs ``(P, K)``."""
        P, K, _ = L.shape
        ms = (self.width_method == "joint-multiscale") if ms is None else ms
        fitter = self._ms_fit if ms else self._fit
        fit = fitter(np.repeat(Z, K, axis=0), np.repeat(Y, K, axis=0), self.network.spread,
                     input_scale=2.0 ** L.reshape(P * K, self.d))
        mse = self._validation_mse(fit).reshape(P, K)
        return fit, np.where(np.isfinite(mse), mse, np.inf)

    def _search(self, Z, Y, *, fine: bool, extra=None, ms=None):
        """Bounded search on log2(spread / rule) for every pattern (stacked passes).

        A candidate set over ``spread_range`` (one octave apart, or a quarter octave with
        ``fine``) trained and validated for all patterns in one stacked pass of P x K
        networks, then two refinement passes at half the step around each pattern's best.
        ``extra``: the carried spreads (``(P,)`` or ``(P, d)``), one more candidate. With
        ``fine`` and ``anisotropic``, then coordinate descent over the inputs' factors
        (module docstring). Returns the chosen networks (a
        BatchFit), their log2 factors ``(P, d)`` and validation MSEs ``(P,)``.
        """
        P, d = Z.shape[0], self.d
        a, b = self.network.log2_range
        n = (int(self.network.n_spreads) - 1) * (4 if fine else 1) + 1
        logs = np.linspace(a, b, n)
        step = (b - a) / (n - 1)
        rows = np.arange(P)
        L = np.repeat(np.tile(logs, (P, 1))[:, :, None], d, axis=2)  # (P, n, d) isotropic
        if extra is not None:
            ex = np.log2(np.asarray(extra, dtype=float) / self.network.spread).reshape(P, -1)
            L = np.concatenate([L, np.broadcast_to(ex, (P, d))[:, None, :]], axis=1)
        best_L = best_mse = best_fit = None

        def consider(L, idx=None):
            """Train and validate the candidates ``L`` of the patterns ``idx`` (default all)
            and keep each pattern's best so far."""
            nonlocal best_L, best_mse, best_fit
            idx = rows if idx is None else idx
            every = idx.size == P
            fit, mse = self._fit_logs(Z if every else Z[idx], Y if every else Y[idx], L, ms)
            sub = np.arange(idx.size)
            j = np.argmin(mse, axis=1)  # the first (lowest spread) of exact ties
            m_j, f_j, L_j = mse[sub, j], fit.take(sub * L.shape[1] + j), L[sub, j]
            if best_fit is None:
                best_L, best_mse, best_fit = L_j, m_j, f_j
            elif every:
                better = m_j < best_mse
                best_L = np.where(better[:, None], L_j, best_L)
                best_mse = np.where(better, m_j, best_mse)
                best_fit = merge_fits(best_fit, f_j, better)
            else:
                better = m_j < best_mse[idx]
                best_L, best_mse = best_L.copy(), best_mse.copy()
                best_L[idx[better]], best_mse[idx[better]] = L_j[better], m_j[better]
                best_fit = put_fits(best_fit, f_j, idx, better)

        def sweep(i, half, st, idx):
            offs = np.arange(-half, half + 1e-9, st)
            offs = offs[offs != 0]
            c = np.repeat(best_L[idx, None, :], offs.size, axis=1)
            c[:, :, i] = np.clip(best_L[idx, i, None] + offs[None, :], a, b)
            return c

        consider(L)
        iso = best_L.mean(axis=1)
        for _ in range(2):  # refine the isotropic factor around its best
            step /= 2.0
            c = np.clip(iso[:, None] + np.array([-step, step])[None, :], a, b)
            consider(np.repeat(c[:, :, None], d, axis=2))
            iso = np.where(np.ptp(best_L, axis=1) == 0, best_L[:, 0], iso)
        if fine and self.network.anisotropic and d > 1 and not ms:
            # coordinate descent over the inputs' factors: rounds of sweeps (a window of +-2
            # octaves at a quarter octave, then +-0.5 octave at an eighth, each input in
            # turn, around the best so far), repeated for the patterns the last round
            # improved, until none does (at most FINE_ROUNDS); then one sweep of +-1/8
            # octave at 1/32 for every pattern
            todo = rows
            for _ in range(FINE_ROUNDS):
                before = best_mse.copy()
                for half, st in FINE_SWEEPS:
                    for i in range(d):
                        consider(sweep(i, half, st, todo), todo)
                todo = np.flatnonzero(best_mse < before * (1.0 - FINE_MIN_GAIN))
                if todo.size == 0:
                    break
            for i in range(d):
                consider(sweep(i, *FINE_POLISH, rows))
        return best_fit, best_L, best_mse

    def _train(self, patterns: np.ndarray, spreads: np.ndarray | None = None, *, final: bool = False,
               modes: np.ndarray | None = None):
        """Targets and the networks of ``patterns`` with the settings' width method.

        ``final``: the selection for a reported network (finer search, the carried spread
        as a candidate). Returns ``(groups, Y, ok)``; ``groups`` is a list of
        ``(index, fit, chosen log2 factors (n, d) or None, width method)``, one per kind
        of network (up to two for the multi-scale methods' final selection and for
        "adaptive", else one) covering all P patterns.
        """
        Y, ok = self._samples(patterns)
        Z = (patterns - self.lower) / self.span
        P = Z.shape[0]
        everyone = np.arange(P)
        wm = self.width_method
        if wm in MULTI_SCALE and final:
            # both selections for every pattern, the better one (validation MSE) reported: the
            # joint search against the coarse multi-scale search around the carried widths, or
            # multiscale's fixed dictionary (a multi-scale OLS by training error can keep
            # neurons far narrower than a space-filling pattern's spacing: docs/cases.md)
            fj, Lj, mj = self._search(Z, Y, fine=True, extra=spreads, ms=False)
            if wm == "multiscale":
                fm, Lm = self._fit(Z, Y, self.network.spread, multiscale=True), None
                mm = self._validation_mse(fm)
            else:
                fm, Lm, mm = self._search(Z, Y, fine=False, extra=spreads, ms=True)
            multi = mm < mj
            kinds = ("adaptive/joint", "adaptive/multiscale") if wm == "adaptive" else (f"{wm}/joint", wm)
            groups = []
            for sel, fit, L, kind in ((~multi, fj, Lj, kinds[0]), (multi, fm, Lm, kinds[1])):
                idx = np.flatnonzero(sel)
                if idx.size:
                    groups.append((idx, fit.take(idx), None if L is None else L[idx], kind))
            return groups, Y, ok
        if wm == "multiscale":
            return [(everyone, self._fit(Z, Y, self.network.spread, multiscale=True), None, wm)], Y, ok
        if wm == "search" or (wm == "joint" and final):
            fit, chosen, _ = self._search(Z, Y, fine=final, extra=spreads if final else None, ms=False)
            return [(everyone, fit, chosen, wm)], Y, ok
        if wm in CARRIED:
            if spreads is None:  # a bare pattern: the rule's spread
                spreads = np.full(P, self.network.spread)
            L = np.log2(np.asarray(spreads, dtype=float) / self.network.spread).reshape(P, -1)
            L = np.broadcast_to(L, (P, self.d))
            multi = (np.full(P, wm == "joint-multiscale") if wm != "adaptive" else
                     (modes if modes is not None else np.zeros(P, dtype=bool)))
            groups = []
            for sel, kind in ((~multi, "joint"), (multi, "joint-multiscale")):
                idx = np.flatnonzero(sel)
                if idx.size:
                    fitter = self._ms_fit if kind == "joint-multiscale" else self._fit
                    Zi, Yi, Li = (Z, Y, L) if idx.size == P else (Z[idx], Y[idx], L[idx])
                    groups.append((idx, fitter(Zi, Yi, self.network.spread, input_scale=2.0 ** Li), Li, kind))
            return groups, Y, ok
        sp = self.network.spread if spreads is None else spreads
        return [(everyone, self._fit(Z, Y, sp), None, wm)], Y, ok

    # -- fitness ----------------------------------------------------------------------
    def fitness(self, particles) -> np.ndarray:
        """Eq. (17)'s objective for a whole generation: validation MSE per particle, ``(P,)``.

        A particle with a sample the plant cannot answer gets +inf.
        """
        patterns, spreads = self.split(particles)
        groups, _, ok = self._train(patterns, spreads, modes=self.modes(particles))
        mse = np.empty(patterns.shape[0])
        for idx, fit, _, _ in groups:
            mse[idx] = self._validation_mse(fit)
        self.n_fitness += patterns.shape[0]
        return np.where(ok & np.isfinite(mse), mse, np.inf)

    __call__ = fitness

    def errors(self, particles) -> tuple[np.ndarray, np.ndarray]:
        """Validation MSE and independent test-set MSE of every particle's network, ``(P,)``
        each, with the width selection of a reported network."""
        patterns, spreads = self.split(particles)
        groups, _, ok = self._train(patterns, spreads, final=True, modes=self.modes(particles))
        grid, test = np.empty(patterns.shape[0]), np.empty(patterns.shape[0])
        Zt = (self.test_points - self.lower) / self.span
        for idx, fit, _, _ in groups:
            grid[idx] = self._validation_mse(fit)
            test_err = predict_batch(fit, Zt) - self.test_truth[None]
            test[idx] = np.mean((test_err * test_err) @ self.output_weights, axis=1)
        self.n_fitness += patterns.shape[0]
        return (np.where(ok & np.isfinite(grid), grid, np.inf), np.where(ok & np.isfinite(test), test, np.inf))

    def score(self, particle) -> PatternScore:
        """Train the network on one particle (a pattern, and with a spread coordinate its
        spread factor) with the width selection of a reported network, and report
        validation and test errors."""
        particle = np.asarray(particle, dtype=float).reshape(1, -1)
        pattern, spreads = self.split(particle)
        groups, Y, ok = self._train(pattern, spreads, final=True, modes=self.modes(particle))
        if not ok[0]:
            raise PlantError("the plant could not evaluate every sample of this pattern")
        _, fit, chosen, wm = groups[0]
        multi = wm in ("multiscale", "joint-multiscale", "adaptive/multiscale")
        # a multi-scale method's pattern where the joint selection won is a joint network
        settings = (replace(self.network, width="joint") if wm.endswith("/joint") else self.network).as_dict()
        iso = chosen is not None and np.ptp(chosen[0]) == 0 and not multi
        if chosen is not None and iso:  # one spread: written as such, no per-input factors
            settings["spread"] = float(self.network.spread * 2.0 ** chosen[0, 0])
            fit = self._fit((pattern - self.lower) / self.span, Y, settings["spread"])
        elif spreads is not None and wm == "rule":
            settings["spread"] = float(np.ravel(spreads)[0])
        if wm == "rule" and spreads is not None:
            wm = "optimized"  # the older optimize_spread option: the swarm chose it
        settings["width_method"] = wm
        if wm == "multiscale":
            settings["spread_factors"] = list(self.network.spread_factors)
        elif multi:
            settings["spread_factors"] = list(JOINT_SPREAD_FACTORS)
        net = RBFNetwork.from_batch(
            fit, 0, settings=settings, lower=self.lower, upper=self.lower + self.span,
            input_names=self.plant.input_names, output_names=self.plant.output_names,
            input_units=[v.unit for v in self.plant.inputs], output_units=[v.unit for v in self.plant.outputs],
        )
        grid_pred = self._predict_validation(fit)[0]
        grid_se = (grid_pred - self.grid_truth) ** 2
        mse = float(np.mean(grid_se @ self.output_weights))
        test_pred = predict_batch(fit, (self.test_points - self.lower) / self.span)[0]
        test_mse = float(np.mean(((test_pred - self.test_truth) ** 2) @ self.output_weights))
        if multi:
            spread = [float(v) for v in net.spreads_]  # one per neuron (times input_scale per input)
        elif chosen is not None and not iso:
            spread = [float(v) for v in net.input_spreads_]  # one per input (anisotropic)
        else:
            spread = float(settings["spread"])
        return PatternScore(pattern[0], Y[0], net, mse, test_mse, grid_pred,
                            mse_per_output=grid_se.mean(axis=0).tolist(), width_method=wm, spread=spread)

    def clone(self) -> "PatternProblem":
        """The same problem (plant, settings, validation and test sets, shared and never
        changed) with counters of its own: for work run beside this one (another thread)."""
        twin = copy.copy(self)
        twin.n_fitness = 0
        twin.n_plant_points = 0
        twin.n_plant_calls = 0
        twin.n_failed_samples = 0
        return twin

    def random_patterns(self, n: int, rng) -> np.ndarray:
        """``(n, D)`` particles with uniformly random patterns (and the rule's spread)."""
        X = np.tile(self.lower, self.n_samples) + rng.uniform(size=(n, self.n_samples * self.d)) * np.tile(
            self.span, self.n_samples)
        return np.hstack([X, np.zeros((n, self.n_spread_coords + self.n_mode_coords))])
