"""Many RBF networks at once, paper eqs. (15)-(16): the optimizer's batched training.

:func:`fit_batch` trains one network per particle (``P`` patterns of ``N`` samples) as
stacked array operations -- newrb's orthogonal-least-squares forward selection, or exact
interpolation -- and :func:`predict_batch` / :func:`predict_grid_batch` evaluate them all.
The conventions (normalized inputs, ``spread`` as newrb's 0.5-distance, per-neuron widths of
a multi-scale network, anisotropic ``input_scale``) are those of :mod:`tilt_surrogate.rbf`,
whose :class:`~tilt_surrogate.rbf.RBFNetwork` is one of these networks with names and units.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.linalg.lapack import dtrtrs as _dtrtrs

__all__ = ["BatchFit", "fit_batch", "predict_batch", "predict_grid_batch", "spread_to_width",
           "default_spread", "default_max_neurons", "merge_fits", "put_fits"]

_LN2x2_SQRT = math.sqrt(2.0 * math.log(2.0))  # 1.1774: h = 0.5 at ||z - c|| = spread

def spread_to_width(spread):
    """Gaussian width s of eq. (16) for a newrb-style spread (h = 0.5 at ``spread``);
    a scalar for a scalar, an array for an array of spreads."""
    if np.ndim(spread) == 0:
        return float(spread) / _LN2x2_SQRT
    return np.asarray(spread, dtype=float) / _LN2x2_SQRT


def default_spread(n_samples: int, n_inputs: int) -> float:
    """The suite's rule for the spread, fixed before any result is seen.

    ``spread = n_samples ** (-1 / n_inputs)``: the side of the hypercube cell that each of
    N evenly spread samples owns in the normalized domain, so neighbouring basis functions
    overlap at about half height. Every method compared at one N uses this same value.
    """
    if n_samples < 1 or n_inputs < 1:
        raise ValueError("n_samples and n_inputs must be positive")
    return float(n_samples) ** (-1.0 / n_inputs)


def default_max_neurons(n_samples: int) -> int:
    """The suite's rule for the neuron limit: ``N - 1`` (the paper's 16 neurons for 17
    samples, section 4.3), at least 1."""
    return max(1, int(n_samples) - 1)


@dataclass
class BatchFit:
    """Many trained networks, stacked along the first axis (P networks, M neuron slots).

    ``centers[p, m]`` are normalized centres, ``active[p, m]`` marks slots in use,
    ``weights[p, m]`` the output weights (zero for inactive slots), ``bias[p]``.
    """

    centers: np.ndarray  # (P, M, d)
    active: np.ndarray  # (P, M) bool
    weights: np.ndarray  # (P, M, k)
    bias: np.ndarray  # (P, k)
    train_mse: np.ndarray  # (P,)
    width: float | np.ndarray  # one width, one per network (P,), or one per neuron slot (P, M)
    input_scale: np.ndarray | None = None  # (P, d) per-input width factors (anisotropic), or None

    @property
    def n_neurons(self) -> np.ndarray:
        return self.active.sum(axis=1)

    def width_of(self, p: int):
        """Network p's width: a float, or its active neurons' widths ``(m,)`` (multi-scale)."""
        if np.ndim(self.width) == 0:
            return float(self.width)
        if np.ndim(self.width) == 1:
            return float(self.width[p])
        return np.asarray(self.width)[p][self.active[p]].copy()

    @property
    def _width3(self):
        """The width shaped to broadcast against (P, n, m) arrays."""
        if np.ndim(self.width) == 0:
            return self.width
        w = np.asarray(self.width)
        return w[:, None, None] if w.ndim == 1 else w[:, None, :]

    def take(self, index) -> "BatchFit":
        """The networks ``index`` (an integer array) of this batch, as a new batch."""
        index = np.asarray(index, dtype=int)
        width = self.width if np.ndim(self.width) == 0 else np.asarray(self.width)[index]
        return BatchFit(self.centers[index], self.active[index], self.weights[index], self.bias[index],
                        self.train_mse[index], width,
                        None if self.input_scale is None else self.input_scale[index])

    def scaled(self, Z: np.ndarray):
        """Points and centres divided by the per-input factors (no-op when isotropic)."""
        if self.input_scale is None:
            return Z, self.centers
        a = self.input_scale[:, None, :]
        return (Z / a if Z.ndim == 3 else Z[None] / a), self.centers / a


def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared distances between the rows of a (..., n, d) and b (..., m, d) -> (..., n, m).

    For few inputs a sum over the coordinates (exact, and much faster than a batched
    matrix product with an inner dimension of 1-8); else the |a|^2 + |b|^2 - 2ab form."""
    d = a.shape[-1]
    if d <= 8:
        d2 = None
        for i in range(d):
            t = a[..., :, None, i] - b[..., None, :, i]
            t *= t
            if d2 is None:
                d2 = t
            else:
                d2 += t
        return d2
    d2 = (
        np.sum(a * a, axis=-1)[..., :, None]
        + np.sum(b * b, axis=-1)[..., None, :]
        - 2.0 * (a @ np.swapaxes(b, -1, -2))
    )
    return np.maximum(d2, 0.0, out=d2)


#: from this many point-centre pairs per network, with 3 or more inputs, the design matrix
#: is one matrix product of augmented vectors (the expanded |a - c|^2, _design) and an exp
#: in place; below it, or with 1-2 inputs, the coordinate sum. Measured on a 2-core
#: machine, design matrix with exp, one BLAS thread: 9 networks x 4096 points x 99 neurons
#: x 5 inputs 95 ms (coordinate sum) -> 14-16 ms (expanded, six passes, session 4) -> 7.2 ms
#: (augmented, two passes); no gain at 2 inputs. Values agree to about 1e-13. Session 7,
#: the training designs too (20 networks, 3 inputs): 60 x 60 pairs 0.68 -> 0.19 ms, the
#: multi-scale 60 x 540 6.8 -> 1.35 ms (a fifth of bump3's fitness), 100 x 100 x 5 inputs
#: 2.9 -> 0.46 ms, equal at 17 x 17 (289 pairs): the threshold was lowered from 65,536 to
#: 2,048, between the two, where the product form is already well ahead.
GEMM_PAIRS = 2_048


def _design(a: np.ndarray, centers: np.ndarray, width) -> np.ndarray:
    """Basis outputs h_j(a_i), eq. (16): (..., n, m); ``width`` a scalar or broadcastable
    (one per network ``(P, 1, 1)`` or one per neuron ``(P, 1, m)``)."""
    d = a.shape[-1]
    if d >= 3 and a.shape[-2] * centers.shape[-2] >= GEMM_PAIRS:
        # -|a - c|^2 / 2s^2 = a.(c / s^2) - |a|^2 / 2s^2 - |c|^2 / 2s^2 as ONE matrix product
        # of augmented vectors [a, |a|^2, 1] . [c / s^2, -1 / 2s^2, -|c|^2 / 2s^2] (per-neuron
        # s allowed), then exp in place: two passes over the (n, m) array instead of six
        inv = 1.0 / np.broadcast_to(np.asarray(width, dtype=float) ** 2, centers.shape[:-2] + (1, centers.shape[-2]))
        inv = np.swapaxes(inv, -1, -2)  # (..., m, 1)
        aa = np.concatenate([a, np.add.reduce(a * a, axis=-1)[..., None], np.ones(a.shape[:-1] + (1,))], axis=-1)
        cc = np.concatenate([centers * inv, -0.5 * inv,
                             -0.5 * np.add.reduce(centers * centers, axis=-1)[..., None] * inv], axis=-1)
        e = aa @ np.swapaxes(cc, -1, -2)
        return np.exp(e, out=e)
    d2 = _sqdist(a, centers)
    d2 *= -0.5 / (width * width)
    return np.exp(d2, out=d2)


#: a multi-scale network's neurons are at least this many times as wide (Gaussian sigma)
#: as the distance from their sample to its nearest other sample (fit_batch); 0 disables
MIN_WIDTH_RATIO = 1.0

#: near-ties in fit_batch's forward selection are judged relative to the larger of the best
#: gain and this fraction of the targets' energy (sum of squares after the bias): at the last
#: step of an interpolating fit every remaining candidate removes the whole residual, whose
#: computed gains then differ by rounding alone (relative spreads of 1e-7 to 2e-5 where the
#: residual is small), so without it the last neuron was picked by rounding noise (with the
#: multi-scale dictionary a 1e-14 change of the targets changed 46-80 of 340 networks and
#: their validation MSE by up to 38 %; docs/method.md, session 7). Gains below about 1e-13
#: of the energy are then all ties, and such a step takes the lowest candidate index
TIE_ENERGY_FRACTION = 1e-6


def _solve_upper(Rt: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Rt x = g for a stack of upper-triangular systems: LAPACK's triangular solve per
    system (scipy.linalg.lapack.dtrtrs; 20 systems of 40: 41 us against 188 us for the
    general np.linalg.solve, the same numbers), the general solve if one is singular."""
    out = np.empty_like(g)
    for p in range(Rt.shape[0]):
        x, info = _dtrtrs(Rt[p], g[p], lower=0)
        if info != 0:
            return np.linalg.solve(Rt, g)
        out[p] = x
    return out


@functools.lru_cache(maxsize=16)
def _upper_triangle(n: int) -> np.ndarray:
    m = np.triu(np.ones((n, n), dtype=bool))
    m.flags.writeable = False
    return m


def fit_batch(
    Z: np.ndarray,
    Y: np.ndarray,
    *,
    spread: float,
    max_neurons: int | None = None,
    mse_goal: float = 0.0,
    method: str = "ols",
    rel_tol: float = 1e-9,
    tie_tol: float = 1e-7,
    spread_factors=None,
    input_scale=None,
    min_width_ratio: float = MIN_WIDTH_RATIO,
) -> BatchFit:
    """Train P networks at once on normalized inputs ``Z[P, N, d]``, targets ``Y[P, N, k]``.

    ``method="ols"``: forward selection by orthogonal least squares (newrb's strategy),
    vectorized over the P networks; a candidate whose orthogonalized basis column keeps
    less than ``rel_tol`` of its norm (a sample on top of a chosen one) is never chosen, and
    candidates within ``tie_tol`` of the best gain (relative to the larger of the best and
    ``TIE_ENERGY_FRACTION`` of the targets' energy after the bias) count as tied and go to
    the lowest candidate index, so rounding noise never decides a choice.
    ``method="exact"``: one neuron per sample (newrbe), solved by least squares.
    ``spread`` is one value or one per network ``(P,)``.

    ``spread_factors`` (with ``method="ols"``): a multi-scale network. The candidates are
    every sample at every spread ``spread * factor``, and the forward selection picks from
    that dictionary (N * S candidates), so a local feature can get a narrow neuron and the
    smooth part wide ones; the result's ``width`` is then one per neuron slot ``(P, M)``.
    ``min_width_ratio`` (multi-scale only; finite, >= 0): a candidate whose width (sigma) is
    below that many times the distance from its sample to the nearest other sample (in the
    inputs as the design sees them: normalized, divided by ``input_scale``) is never chosen,
    so no neuron fits one sample alone (the OLS by training error would take such spikes
    on a space-filling pattern, and they wreck the fit between samples: docs/method.md,
    session 6); 0 keeps every candidate.

    ``input_scale`` ``(d,)`` or ``(P, d)``: anisotropic widths, the width along input i
    being the spread's width times ``input_scale[i]``.
    """
    Z = np.asarray(Z, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if Z.ndim != 3 or Y.ndim != 3 or Z.shape[:2] != Y.shape[:2]:
        raise ValueError(f"fit_batch wants Z[P, N, d] and Y[P, N, k], got {Z.shape} and {Y.shape}")
    P, N, d_in = Z.shape
    scale = None
    Zk = Z
    if input_scale is not None:
        scale = np.broadcast_to(np.asarray(input_scale, dtype=float), (P, d_in)).copy()
        if not np.all(np.isfinite(scale) & (scale > 0)):
            raise ValueError("every input_scale must be positive and finite")
        Zk = Z / scale[:, None, :]
    width = spread_to_width(spread)
    if np.ndim(width) != 0:
        width = np.broadcast_to(np.asarray(width, dtype=float), (P,)).copy()
        if not np.all(width > 0):
            raise ValueError("every spread must be positive")
    cand = Z
    cand_width = None
    if spread_factors is not None:
        if method != "ols":
            raise ValueError("spread_factors (a multi-scale network) needs method='ols'")
        f = np.asarray(spread_factors, dtype=float).reshape(-1)
        if f.size < 1 or not np.all(np.isfinite(f) & (f > 0)):
            raise ValueError("spread_factors must be positive finite numbers")
        base = np.broadcast_to(np.asarray(width, dtype=float), (P,))
        cand_width = np.tile(base[:, None] * f[None, :], (1, N))  # (P, N*S): sample-major
        cand = np.repeat(Z, f.size, axis=1)  # (P, N*S, d)
        candk = np.repeat(Zk, f.size, axis=1)
        K = _design(Zk, candk, cand_width[:, None, :])  # (P, N, N*S)
    else:
        K = _design(Zk, Zk, width if np.ndim(width) == 0 else width[:, None, None])  # (P, N, N): column j = sample j
    ones = np.ones((P, N, 1))
    n_cand = K.shape[2]

    if method == "exact":
        A = np.concatenate([ones, K], axis=2)
        coef = np.linalg.pinv(A, rcond=1e-12) @ Y  # (P, N+1, k)
        resid = Y - A @ coef
        return BatchFit(
            centers=Z.copy(),
            active=np.ones((P, N), dtype=bool),
            weights=coef[:, 1:, :],
            bias=coef[:, 0, :],
            train_mse=np.mean(np.sum(resid**2, axis=2), axis=1),
            width=width,
            input_scale=scale,
        )
    if method != "ols":
        raise ValueError(f"unknown training method {method!r}; use 'ols' or 'exact'")

    M = N if max_neurons is None else int(max_neurons)
    if not 1 <= M <= n_cand or (cand_width is None and M > N):
        raise ValueError(f"max_neurons must be between 1 and the number of samples {N}, got {M}")
    pidx = np.arange(P)

    # Bias first: it is always in the model (newrb's output bias).
    q0 = ones[:, :, 0] / math.sqrt(N)  # (P, N)
    R = Y - q0[:, :, None] * np.einsum("pn,pnk->pk", q0, Y)[:, None, :]
    colmean = np.einsum("pn,pnj->pj", q0, K) / math.sqrt(N)  # (P, candidates): each column's mean
    norm0 = np.einsum("pnj,pnj->pj", K, K)
    QT = np.zeros((P, M + 1, N))  # the orthonormal basis, one row per chosen column (row 0: the bias)
    QT[:, 0, :] = q0
    floor = rel_tol * norm0  # a column keeping less of its norm is never chosen; +inf once chosen
    if not (math.isfinite(min_width_ratio) and min_width_ratio >= 0):
        raise ValueError(f"min_width_ratio must be finite and >= 0, got {min_width_ratio}")
    if cand_width is not None and min_width_ratio > 0:  # no neuron narrower than its sample's gap
        D2 = _sqdist(Zk, Zk)
        D2[:, np.arange(N), np.arange(N)] = np.inf
        gap = np.sqrt(np.min(D2, axis=2))  # (P, N): to the nearest other sample, scaled inputs
        floor = np.where(cand_width < min_width_ratio * np.repeat(gap, cand_width.shape[1] // N, axis=1),
                         np.inf, floor)
    sel = np.zeros((P, M), dtype=int)
    active = np.zeros((P, M), dtype=bool)
    add = np.add.reduce  # np.sum / np.mean without their Python wrappers (the same sums)
    every = np.logical_and.reduce  # .all() without its wrapper
    energy = add(add(R * R, axis=2), axis=1)  # (P,): sum of squares of the residual targets
    goal = mse_goal * N
    # newrb's goal: a network stops once its training residual's energy is at most N x goal,
    # the energy tracked by the rank-one updates below. Without a goal (0) only targets that
    # the bias fits exactly stop (at once): the tracked energy can round to <= 0 while the
    # true residual is still positive, and that must not end a network early
    live = energy > 0
    # gains are compared relative to the best, but never finer than a millionth of the
    # targets' energy after the bias (TIE_ENERGY_FRACTION): below that they are rounding
    tie_floor = TIE_ENERGY_FRACTION * energy
    # The candidates' columns orthogonalized against the chosen ones are never formed: with
    # Q orthonormal, candidate j's residual column is C_j - Q_t (Q_t^T C_j), so its squared
    # norm and its projection on the residual targets follow by rank-one updates from one
    # product Ct q per step (v = C^T q), and only the chosen column is built (twice
    # orthogonalized, so Q stays orthonormal to rounding; Q is held row by row, QT, so each
    # pass reads contiguous rows). One pass over the candidates per step instead of five.
    # the candidates' columns with their mean removed (orthogonal to the bias), transposed:
    # (P, candidates, N samples), never changed; K of the samples at one width per network
    # (or per input) is exactly symmetric in the coordinate-sum form (_sqdist, up to 8
    # inputs, outside the matrix-product form of _design), so its transpose is K itself
    exact_symmetric = cand_width is None and (d_in < 3 or (d_in <= 8 and N * N < GEMM_PAIRS))
    Kt = K if exact_symmetric else np.swapaxes(K, 1, 2)
    Ct = np.subtract(Kt, colmean[:, :, None], order="C")
    norms = np.einsum("pjn,pjn->pj", Ct, Ct)  # (P, candidates): squared norms of the residual columns
    proj = Ct @ R  # (P, candidates, k): their projections on the residual targets
    single = Y.shape[2] == 1
    gain = np.empty((P, n_cand))
    for t in range(M):
        gain.fill(-np.inf)
        np.divide(np.square(proj[:, :, 0]) if single else add(proj * proj, axis=2), norms, out=gain,
                  where=norms > floor)
        # Near-ties go to the lowest candidate index: with N - 1 neurons the last step is an
        # exact tie (any remaining sample interpolates), and rounding noise in the targets
        # (1e-16) must not decide which sample is left out.
        best = np.maximum.reduce(gain, axis=1)
        j = (gain >= (best - tie_tol * np.maximum(best, tie_floor))[:, None]).argmax(axis=1)  # gains >= 0
        go = np.isfinite(best)  # (the chosen gain is finite exactly when the best is)
        go &= (energy > goal) if goal > 0 else live
        all_go = bool(every(go))
        if not all_go and not np.logical_or.reduce(go):
            break
        q = Ct[pidx, j, None, :]  # (P, 1, N): the chosen column, orthogonalized against Q twice
        Qt = QT[:, :t + 1]  # the basis so far, one contiguous row per vector
        for _ in range(2):
            q = q - (q @ Qt.transpose(0, 2, 1)) @ Qt
        nq = np.sqrt(add(q * q, axis=2))  # (P, 1)
        if all_go and np.minimum.reduce(nq, axis=None) > 0:
            q /= nq[:, :, None]
        else:
            q /= np.where(go[:, None] & (nq > 0), nq, 1.0)[:, :, None]
            q[~go] = 0.0
        QT[:, t + 1, :] = q[:, 0, :]
        qc = q.transpose(0, 2, 1)
        v = Ct @ qc  # (P, candidates, 1) = (residual columns) . q
        # q is orthogonal to the chosen columns, so q . R is q . (the residual targets); the
        # residual's energy falls by |q . R|^2
        qR = q @ R  # (P, 1, k)
        proj -= v * qR
        v = v[:, :, 0]
        norms -= v * v
        if goal > 0:  # (only the goal's test reads it)
            energy -= np.square(qR[:, 0, 0]) if single else add(qR[:, 0, :] * qR[:, 0, :], axis=1)
        if all_go:
            floor[pidx, j] = np.inf
        else:
            floor[pidx[go], j[go]] = np.inf
        sel[:, t] = j
        active[:, t] = go

    # Output weights in the original basis: A = Q Rt with Rt upper triangular; solve
    # Rt w = Q^T Y (inactive slots get an identity row and zero right-hand side).
    # the chosen columns K[p, :, sel[p]] (a row gather of Kt, K^T or K itself where it is
    # exactly symmetric: the same numbers as take_along_axis, several times faster), into a
    # C-ordered A (the products below then round as before)
    A = np.empty((P, N, M + 1))
    A[:, :, 0] = 1.0
    A[:, :, 1:] = np.swapaxes(Kt[pidx[:, None], sel], 1, 2)
    act1 = np.concatenate([np.ones((P, 1), dtype=bool), active], axis=1)
    A *= act1[:, None, :]
    Rt = QT @ A  # (P, M+1, M+1)
    mask2 = act1[:, :, None] & act1[:, None, :]
    mask2 &= _upper_triangle(M + 1)  # upper triangle, active rows and columns
    Rt *= mask2
    diag = np.arange(M + 1)
    Rt[:, diag, diag] = np.where(act1, Rt[:, diag, diag], 1.0)
    g = QT @ Y  # (P, M+1, k); zero for inactive slots (their rows of QT are zero)
    coef = _solve_upper(Rt, g)
    centers = np.take_along_axis(cand, sel[:, :, None], axis=1)
    if cand_width is not None:
        width = np.take_along_axis(cand_width, sel, axis=1)  # (P, M)
    resid = Y - A @ coef
    return BatchFit(
        centers=centers,
        active=active,
        weights=coef[:, 1:, :] * active[:, :, None],
        bias=coef[:, 0, :],
        train_mse=np.mean(np.sum(resid**2, axis=2), axis=1),
        width=width,
        input_scale=scale,
    )


def predict_batch(fit: BatchFit, Z: np.ndarray) -> np.ndarray:
    """Outputs of the P networks of ``fit`` at normalized points.

    ``Z`` is ``(G, d)`` (the same points for every network, e.g. a validation grid) or
    ``(P, G, d)``; returns ``(P, G, k)``.
    """
    Zs, C = fit.scaled(np.asarray(Z, dtype=float))
    H = _design(Zs, C, fit._width3)  # (P, G, M)
    return H @ fit.weights + fit.bias[:, None, :]


def predict_grid_batch(fit: BatchFit, axes: Sequence[np.ndarray]) -> np.ndarray:
    """Outputs of the P networks on a tensor grid, using the Gaussian's separability.

    ``axes[i]`` are the normalized coordinates along input i; the grid is their
    ``meshgrid(..., indexing="ij")`` flattened in C order, so the result ``(P, G, k)``
    equals ``predict_batch(fit, grid_points)`` to rounding, at a fraction of the cost:
    exp(-|z - c|^2 / 2s^2) = prod_i exp(-(z_i - c_i)^2 / 2s^2).
    """
    if len(axes) != fit.centers.shape[2]:
        raise ValueError(f"grid has {len(axes)} axes, networks have {fit.centers.shape[2]} inputs")
    per_neuron = np.ndim(fit.width) == 2
    if per_neuron:
        scale = -0.5 / (fit._width3 * fit._width3)
    else:
        root = np.sqrt(0.5) / fit._width3  # exp(-(root * diff)^2), one width per network or one in all
    factors = []
    for i, ax in enumerate(axes):
        ax = np.asarray(ax, dtype=float)
        if per_neuron:
            diff = ax[None, :, None] - fit.centers[:, None, :, i]  # (P, Gi, M)
            if fit.input_scale is not None:
                diff = diff / fit.input_scale[:, i, None, None]
            factors.append(np.exp(scale * diff * diff))
            continue
        r = root if fit.input_scale is None else root / fit.input_scale[:, i, None, None]
        # the coordinates scaled before the difference: one pass over the (P, Gi, M) array
        # to form it, then square, negate and exp in place
        diff = ax[None, :, None] * r - fit.centers[:, None, :, i] * r
        np.square(diff, out=diff)
        np.negative(diff, out=diff)
        factors.append(np.exp(diff, out=diff))
    P, M, k = fit.weights.shape
    # B[p, m, (g_1, ..., g_{d-1}, k)] = prod_{i>0} f_i[p, g_i, m] * W[p, m, k], then one
    # batched matrix product with the first axis' factor sums over the neurons m.
    acc = fit.weights
    for f in reversed(factors[1:]):
        acc = (np.swapaxes(f, 1, 2)[:, :, :, None] * acc[:, :, None, :]).reshape(P, M, -1)
    out = factors[0] @ acc  # (P, G_0, G_1 * ... * k)
    return out.reshape(P, -1, k) + fit.bias[:, None, :]


def merge_fits(a, b, take_b: np.ndarray):
    """Per network: ``b``'s network where ``take_b``, else ``a``'s (same shapes)."""
    t = np.asarray(take_b, dtype=bool)

    def pick(x, y):
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            return x if not t.any() else (y if t.all() else np.where(t, y, x))
        x = np.broadcast_to(x, (t.size,) + np.shape(y)[1:]) if np.ndim(x) == 0 else x
        y = np.broadcast_to(y, (t.size,) + np.shape(x)[1:]) if np.ndim(y) == 0 else y
        return np.where(t.reshape((-1,) + (1,) * (np.ndim(x) - 1)), y, x)

    scale = None if a.input_scale is None else pick(a.input_scale, b.input_scale)
    return BatchFit(pick(a.centers, b.centers), pick(a.active, b.active), pick(a.weights, b.weights),
                    pick(a.bias, b.bias), pick(a.train_mse, b.train_mse), pick(a.width, b.width), scale)


def put_fits(a, b, idx: np.ndarray, take: np.ndarray):
    """``a`` with its networks ``idx[take]`` replaced by ``b``'s networks ``take`` (``b``
    holds one network per entry of ``idx``)."""
    rows = idx[take]
    if rows.size == 0:
        return a
    P = a.centers.shape[0]

    def put(x, y):
        if np.ndim(x) == 0 and np.ndim(y) == 0 and x == y:
            return x
        x = np.full((P,) + np.shape(y)[1:], x) if np.ndim(x) == 0 else np.array(x, copy=True)
        x[rows] = y[take] if np.ndim(y) else y
        return x

    scale = None if a.input_scale is None else put(a.input_scale, b.input_scale)
    return BatchFit(put(a.centers, b.centers), put(a.active, b.active), put(a.weights, b.weights),
                    put(a.bias, b.bias), put(a.train_mse, b.train_mse), put(a.width, b.width), scale)
