"""The plant interface: "a vectorized field to approximate".

Every field the suite approximates -- the paper's test function (eq. 22), the Van der
Pol oscillator (eq. 23), the XV-15 flight dynamics model (eq. 14) and a user's own
function -- is a :class:`Plant`: named inputs with units and bounds, named outputs with
units, and ``evaluate(inputs[N, d]) -> outputs[N, k]`` computed as array operations over
the N points (no Python loop over points).

The same interface is what the optimizer calls a "model client": an in-process plant
and a ROS service proxy both answer ``evaluate``; the optimizer never knows which.
"""
from __future__ import annotations

import importlib
import inspect
import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

__all__ = [
    "Variable",
    "Plant",
    "PlantError",
    "PlantEvaluationError",
    "BatchResult",
    "FunctionPlant",
    "load_plant_spec",
]


class PlantError(ValueError):
    """Bad input to a plant: wrong shape, NaN, out of bounds, unknown name."""


class PlantEvaluationError(RuntimeError):
    """The plant could not produce a finite answer for some points."""

    def __init__(self, message: str, failed_indices: np.ndarray):
        super().__init__(message)
        self.failed_indices = failed_indices


@dataclass(frozen=True)
class Variable:
    """One named, dimensioned input or output of a plant.

    ``lower``/``upper`` are the range over which the plant is valid (inputs) or
    ``-inf``/``inf`` when unbounded (outputs).
    """

    name: str
    unit: str = "-"
    lower: float = -math.inf
    upper: float = math.inf
    description: str = ""

    def __post_init__(self):
        if not self.name or not isinstance(self.name, str):
            raise PlantError("a variable needs a non-empty string name")
        lo, hi = float(self.lower), float(self.upper)
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise PlantError(
                f"variable {self.name!r}: bounds must satisfy lower < upper, got [{lo}, {hi}]"
            )

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.lower) and math.isfinite(self.upper)


@dataclass
class BatchResult:
    """Outputs with a per-point status, as a model service answers a batch.

    ``ok[i]`` is False where the plant could not converge or produced a non-finite value;
    ``outputs[i]`` is then NaN, and ``messages[i]`` says why.
    """

    outputs: np.ndarray
    ok: np.ndarray
    messages: list[str]

    @property
    def all_ok(self) -> bool:
        return bool(np.all(self.ok))


class Plant:
    """Base class for a vectorized field ``y = F(x)``.

    Subclasses set ``name``, ``inputs`` and ``outputs`` (tuples of :class:`Variable`)
    and implement :meth:`_evaluate`, which receives a validated float array ``(N, d)``
    and returns ``(outputs (N, k), ok (N,) bool)`` or just ``outputs``.
    """

    name: str = "plant"
    description: str = ""
    inputs: tuple[Variable, ...] = ()
    outputs: tuple[Variable, ...] = ()
    #: the largest batch one call accepts (a guard against runaway requests)
    max_batch: int = 10_000_000

    # -- metadata ---------------------------------------------------------------------
    @property
    def input_names(self) -> list[str]:
        return [v.name for v in self.inputs]

    @property
    def output_names(self) -> list[str]:
        return [v.name for v in self.outputs]

    @property
    def input_dim(self) -> int:
        return len(self.inputs)

    @property
    def output_dim(self) -> int:
        return len(self.outputs)

    @property
    def bounds(self) -> np.ndarray:
        """``(d, 2)`` array of [lower, upper] per input."""
        return np.array([[v.lower, v.upper] for v in self.inputs], dtype=float)

    def output_index(self, names: Sequence[str] | None) -> np.ndarray:
        """Column indices of the named outputs (all outputs when ``names`` is None)."""
        if names is None or len(names) == 0:
            return np.arange(self.output_dim)
        known = self.output_names
        idx = []
        twice = sorted({n for n in names if list(names).count(n) > 1})
        if twice:
            raise PlantError(f"plant {self.name!r}: output(s) {twice} named more than once")
        for n in names:
            if n not in known:
                raise PlantError(f"plant {self.name!r} has no output {n!r}; outputs are {known}")
            idx.append(known.index(n))
        return np.asarray(idx, dtype=int)

    def describe(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "inputs": [v.__dict__.copy() for v in self.inputs],
            "outputs": [v.__dict__.copy() for v in self.outputs],
        }

    # -- evaluation -------------------------------------------------------------------
    def validate_inputs(self, inputs, *, check_bounds: bool = True) -> np.ndarray:
        """Return ``inputs`` as a float ``(N, d)`` array or raise :class:`PlantError`."""
        x = np.asarray(inputs, dtype=float)
        if x.ndim == 1 and self.input_dim == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[1] != self.input_dim:
            raise PlantError(
                f"plant {self.name!r} takes inputs of shape (N, {self.input_dim}) "
                f"({', '.join(self.input_names)}), got shape {np.shape(inputs)}"
            )
        if x.shape[0] > self.max_batch:
            raise PlantError(
                f"plant {self.name!r}: batch of {x.shape[0]} points exceeds the limit of {self.max_batch}"
            )
        bad = ~np.isfinite(x)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise PlantError(
                f"plant {self.name!r}: input {self.input_names[j]!r} of point {i} is {x[i, j]} "
                f"({int(bad.any(axis=1).sum())} point(s) with NaN or infinite inputs)"
            )
        if check_bounds:
            b = self.bounds
            tol = 1e-9 * np.maximum(1.0, np.abs(b))
            low = x < (b[:, 0] - tol[:, 0])
            high = x > (b[:, 1] + tol[:, 1])
            out = low | high
            if out.any():
                i, j = np.argwhere(out)[0]
                v = self.inputs[j]
                raise PlantError(
                    f"plant {self.name!r}: input {v.name!r} of point {i} is {x[i, j]}"
                    f"{'' if v.unit in ('', '-') else ' ' + v.unit}, "
                    f"outside its range [{v.lower}, {v.upper}] "
                    f"({int(out.any(axis=1).sum())} point(s) out of range)"
                )
        return x

    def _evaluate(self, x: np.ndarray):  # pragma: no cover - abstract
        raise NotImplementedError

    def evaluate_batch(self, inputs, *, check_bounds: bool = True) -> BatchResult:
        """Evaluate with a per-point status; never raises for a point that fails."""
        x = self.validate_inputs(inputs, check_bounds=check_bounds)
        if x.shape[0] == 0:  # nothing to evaluate: the same empty answer from every plant
            return BatchResult(np.empty((0, self.output_dim)), np.empty(0, dtype=bool), [])
        try:
            res = self._evaluate(x)
        except SystemExit as exc:  # a user's plant must not end the program silently
            raise PlantError(f"plant {self.name!r} called sys.exit({exc.code!r}) while evaluating "
                             f"{x.shape[0]} point(s)") from None
        if isinstance(res, tuple):
            y, ok = res
            ok = np.asarray(ok, dtype=bool).copy()
        else:
            y, ok = res, np.ones(x.shape[0], dtype=bool)
        y = np.array(y, dtype=float, copy=True)
        if y.ndim == 1 and self.output_dim == 1:
            y = y[:, None]
        if y.shape != (x.shape[0], self.output_dim):
            raise PlantError(
                f"plant {self.name!r} returned shape {y.shape}, expected {(x.shape[0], self.output_dim)}"
            )
        finite = np.all(np.isfinite(y), axis=1)
        # an output so large that its square overflows would turn every MSE into inf
        huge = finite & np.any(np.abs(y) > MAX_OUTPUT_MAGNITUDE, axis=1)
        messages = [""] * x.shape[0]
        for i in np.flatnonzero(~ok):
            messages[i] = "did not converge"
        for i in np.flatnonzero(ok & ~finite):
            messages[i] = "non-finite output"
        for i in np.flatnonzero(ok & huge):
            messages[i] = f"output magnitude above {MAX_OUTPUT_MAGNITUDE:g} (its squared error would overflow)"
        ok &= finite & ~huge
        y[~ok] = np.nan
        return BatchResult(y, ok, messages)

    def evaluate(self, inputs, *, check_bounds: bool = True) -> np.ndarray:
        """``outputs[N, k]`` for ``inputs[N, d]``; raises if any point fails."""
        res = self.evaluate_batch(inputs, check_bounds=check_bounds)
        if not res.all_ok:
            bad = np.flatnonzero(~res.ok)
            raise PlantEvaluationError(
                f"plant {self.name!r}: {bad.size} of {res.ok.size} point(s) gave no finite "
                f"answer (first: point {bad[0]}, {res.messages[bad[0]]})",
                bad,
            )
        return res.outputs

    __call__ = evaluate


def _as_variables(spec, kind: str, bounded: bool) -> tuple[Variable, ...]:
    out = []
    for item in spec:
        if isinstance(item, Variable):
            out.append(item)
        elif isinstance(item, Mapping):
            out.append(Variable(**item))
        elif isinstance(item, str):
            out.append(Variable(item))
        else:
            raise PlantError(f"cannot read {kind} variable from {item!r}")
    if bounded:
        for v in out:
            if not v.bounded:
                raise PlantError(f"{kind} {v.name!r} needs finite bounds")
    return tuple(out)


#: outputs above this magnitude count as failed points: their squares overflow float64
MAX_OUTPUT_MAGNITUDE = 1e150


class FunctionPlant(Plant):
    """A plant around any vectorized callable ``f(X[N, d]) -> Y[N, k]`` (or ``Y[N]``).

    >>> import numpy as np
    >>> p = FunctionPlant(lambda X: X[:, 0] * X[:, 1], bounds=[(0, 1), (0, 2)])
    >>> p.evaluate(np.array([[0.5, 2.0]]))
    array([[1.]])
    """

    def __init__(
        self,
        function: Callable[[np.ndarray], np.ndarray],
        bounds: Sequence[Sequence[float]] | None = None,
        *,
        inputs: Sequence | None = None,
        outputs: Sequence | None = None,
        name: str | None = None,
        description: str = "",
    ):
        if not callable(function):
            raise PlantError(f"{function!r} is not callable")
        self.function = function
        self.name = name or getattr(function, "__name__", "function")
        self.description = description or (function.__doc__ or "").strip().split("\n")[0]
        if inputs is None:
            if bounds is None:
                raise PlantError("FunctionPlant needs bounds or inputs with bounds")
            bounds = np.asarray(bounds, dtype=float)
            if bounds.ndim != 2 or bounds.shape[1] != 2:
                raise PlantError(f"bounds must be a sequence of (lower, upper) pairs, got shape {bounds.shape}")
            inputs = [Variable(f"x{i + 1}", "-", lo, hi) for i, (lo, hi) in enumerate(bounds)]
        elif bounds is not None:
            bounds = np.asarray(bounds, dtype=float)
            inputs = [
                Variable(v if isinstance(v, str) else v["name"], "-", lo, hi)
                if not isinstance(v, Variable)
                else Variable(v.name, v.unit, lo, hi, v.description)
                for v, (lo, hi) in zip(inputs, bounds)
            ]
        self.inputs = _as_variables(inputs, "input", bounded=True)
        if outputs is None:
            outputs = ["y"]
        self.outputs = _as_variables(outputs, "output", bounded=False)

    def _evaluate(self, x):
        try:
            # a copy: a function that changes its X in place (X -= 0.5) must not move the
            # suite's own pattern and grid arrays
            raw = self.function(np.array(x, dtype=float, copy=True))
            if np.iscomplexobj(raw):  # real values typed complex (scimath, fft) are taken as real
                if np.any(np.imag(raw) != 0):
                    raise PlantError(f"plant {self.name!r} returned complex values; outputs must be real numbers")
                raw = np.real(raw)
            y = np.asarray(raw, dtype=float)
        except PlantError:
            raise
        except Exception as exc:  # a user's function failing is bad input to the suite
            raise PlantError(
                f"plant {self.name!r} raised {type(exc).__name__}: {exc} (called with X of shape {x.shape}: "
                f"{self.input_dim} input(s) from its bounds)"
            ) from exc
        if y.ndim == 1:
            y = y[:, None]
        if y.ndim != 2 or y.shape[0] != x.shape[0]:
            raise PlantError(f"plant {self.name!r} returned shape {y.shape} for {x.shape[0]} points; "
                             f"it must return Y[N] or Y[N, k]")
        return y


def _probe_outputs(function, bounds, spec: str) -> list[str]:
    """The outputs of a plain function plant: ``["y"]`` for Y[N] or Y[N, 1], ``["y0", ...,
    "y{k-1}"]`` for Y[N, k] with k >= 2, learned from one call at the centre of the box
    (its answer is not otherwise used). A probe that fails in any way (an error, a shape
    that is not Y[1] or Y[1, k], a SystemExit) gives ``["y"]``: the run's first real batch
    then reports the problem as it always did."""
    b = np.asarray(bounds, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2:
        return ["y"]  # FunctionPlant names the problem with the bounds
    probe = FunctionPlant(function, bounds, name=spec.split(":", 1)[1])
    try:
        y = probe._evaluate(b.mean(axis=1)[None, :])
    except (Exception, SystemExit):  # noqa: BLE001 - reported by the first real call instead
        return ["y"]
    k = y.shape[1] if y.ndim == 2 and y.shape[0] == 1 else 1
    return [f"y{i}" for i in range(k)] if k >= 2 else ["y"]


def load_plant_spec(spec: str, bounds: Sequence[Sequence[float]] | None = None) -> Plant:
    """Load a user's plant from ``"module:attribute"``.

    The attribute may be a :class:`Plant` instance, a zero-argument factory returning
    one, or a vectorized callable (then ``bounds`` is required) returning Y[N] (one output,
    ``y``) or Y[N, k] (outputs ``y0 .. y{k-1}``: k is learned from one call at the centre
    of the box).
    """
    if ":" not in spec:
        raise PlantError(f"plant spec {spec!r} must look like 'module:function'")
    mod_name, attr = spec.split(":", 1)
    import os
    import sys

    if os.getcwd() not in sys.path and "" not in sys.path:  # modules in the current folder, as `python -m`
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(mod_name)
    except ImportError as exc:
        raise PlantError(f"cannot import module {mod_name!r} for plant {spec!r}: {exc}") from exc
    except SystemExit as exc:
        raise PlantError(f"importing module {mod_name!r} for plant {spec!r} called sys.exit({exc.code!r})") from None
    except Exception as exc:  # noqa: BLE001 - a broken user module is bad input
        raise PlantError(f"importing module {mod_name!r} for plant {spec!r} raised "
                         f"{type(exc).__name__}: {exc}") from exc
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PlantError(f"module {mod_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if isinstance(obj, Plant):
        return obj
    if isinstance(obj, type) and issubclass(obj, Plant):
        return obj()
    if callable(obj):
        if bounds is None:
            # A factory: callable without arguments (judged from its signature, never by
            # calling a function that needs an argument) that returns a Plant.
            try:
                params = inspect.signature(obj).parameters.values()
                factory = all(p.default is not p.empty or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
                              for p in params)
            except (TypeError, ValueError):
                factory = False
            try:
                made = obj() if factory else None
            except SystemExit as exc:
                raise PlantError(f"plant factory {spec!r} called sys.exit({exc.code!r})") from None
            if isinstance(made, Plant):
                return made
            raise PlantError(f"plant {spec!r} is a plain function: give its bounds (--bounds)")
        return FunctionPlant(obj, bounds, name=attr, outputs=_probe_outputs(obj, bounds, spec))
    raise PlantError(f"{spec!r} is neither a Plant nor a callable")
