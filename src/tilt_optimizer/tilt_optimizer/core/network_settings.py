"""The network setting of a sample-pattern study (docs/method.md): the rule's spread and
neuron limit, how each pattern's width is chosen (``WIDTH_METHODS``, described in
:mod:`tilt_optimizer.core.pattern`) and the final selection's constants. Fixed before any
result, the same for every method compared at one N.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from tilt_surrogate.rbf import default_max_neurons, default_spread

__all__ = ["NetworkSettings", "WIDTH_METHODS", "DEFAULT_WIDTH", "CARRIED", "MULTI_SCALE", "FINE_SWEEPS", "FINE_ROUNDS",
           "FINE_MIN_GAIN", "FINE_POLISH", "DEFAULT_SPREAD_FACTORS", "JOINT_SPREAD_FACTORS"]

#: the width methods (NetworkSettings.width); tilt_optimizer.core.pattern's docstring describes them
WIDTH_METHODS = ("joint", "search", "rule", "multiscale", "joint-multiscale", "adaptive")
#: width methods whose particles carry learned widths
CARRIED = ("joint", "joint-multiscale", "adaptive")
#: width methods with multi-scale networks: a reported network is the better of the
#: multi-scale one and the joint selection's (PatternProblem._train)
MULTI_SCALE = ("multiscale", "joint-multiscale", "adaptive")
#: the default, chosen by the study in docs/method.md
DEFAULT_WIDTH = "joint"
#: the final selection's sweeps over each input's log2 width factor: (half window, step)
#: in octaves, each around the best so far
FINE_SWEEPS = ((2.0, 0.25), (0.5, 0.125))
#: rounds of FINE_SWEEPS at most, a round after the first only for the patterns the last
#: round improved
FINE_ROUNDS = 4
#: a pattern gets another round only if the last one lowered its MSE by this fraction
FINE_MIN_GAIN = 0.01
#: the last sweep of every input: (half window, step) in octaves
FINE_POLISH = (0.125, 0.03125)
#: the multi-scale dictionary's spreads, as factors of the rule spread
DEFAULT_SPREAD_FACTORS = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
#: "joint-multiscale": the dictionary's spreads as factors of the carried (learned) widths
JOINT_SPREAD_FACTORS = (0.125, 0.25, 0.5, 1.0)


@dataclass(frozen=True)
class NetworkSettings:
    """The network used for every method compared at one N (fixed before any result).

    ``spread`` is the rule's spread (N^(-1/d), or the case's); ``width`` says how each
    pattern's spread is chosen around it (``WIDTH_METHODS``): with "joint" and "search"
    the spread ranges over ``spread * spread_range`` (factors, default 1/8 to 32),
    "search" with ``n_spreads`` candidates in its coarse pass; "multiscale" uses
    ``spread * spread_factors`` as its dictionary; "rule" keeps ``spread``.
    """

    spread: float
    max_neurons: int
    method: str = "ols"
    mse_goal: float = 0.0
    width: str = DEFAULT_WIDTH
    spread_range: tuple = (0.125, 32.0)
    n_spreads: int = 9
    spread_factors: tuple = DEFAULT_SPREAD_FACTORS
    anisotropic: bool = True

    def __post_init__(self):
        if self.width not in WIDTH_METHODS:
            raise ValueError(f"unknown width method {self.width!r}; use one of {', '.join(WIDTH_METHODS)}")
        lo, hi = (float(v) for v in self.spread_range)
        if not (0 < lo <= 1 <= hi and math.isfinite(hi)):
            raise ValueError(f"spread_range must be factors lo <= 1 <= hi around the rule, got {self.spread_range}")
        if int(self.n_spreads) < 2:
            raise ValueError("n_spreads must be at least 2")
        if not (self.spread > 0 and math.isfinite(self.spread)):
            raise ValueError(f"spread must be positive and finite, got {self.spread}")

    @classmethod
    def rule(cls, n_samples: int, n_inputs: int, *, spread: float | None = None,
             max_neurons: int | None = None, method: str = "ols", width: str = "rule",
             **options) -> "NetworkSettings":
        """The suite's documented rule: spread N^(-1/d), N - 1 neurons (docs/method.md).

        ``width`` defaults to "rule" here (this constructor's meaning since version 1, and
        what callers that treat a particle as a bare pattern need); pass
        ``width=DEFAULT_WIDTH`` (or another of ``WIDTH_METHODS``) for learned widths, which
        is what ``PatternProblem(network=None)`` uses. ``options`` as the constructor."""
        return cls(
            spread=float(spread) if spread is not None else default_spread(n_samples, n_inputs),
            max_neurons=int(max_neurons) if max_neurons is not None else default_max_neurons(n_samples),
            method=method, width=width, **options,
        )

    @property
    def log2_range(self) -> tuple[float, float]:
        return (math.log2(self.spread_range[0]), math.log2(self.spread_range[1]))

    def as_dict(self) -> dict:
        out = {"spread": self.spread, "max_neurons": self.max_neurons, "method": self.method,
               "mse_goal": self.mse_goal, "width_method": self.width}
        if self.width in ("joint", "search"):
            out["spread_range"] = [float(v) for v in self.spread_range]
        if self.width == "search":
            out["n_spreads"] = int(self.n_spreads)
        if self.width == "multiscale":
            out["spread_factors"] = [float(v) for v in self.spread_factors]
        if self.width in ("joint", "search"):
            out["anisotropic"] = bool(self.anisotropic)
        return out
