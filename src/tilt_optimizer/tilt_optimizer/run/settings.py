"""The typed settings of one run and its typed result.

:class:`RunSettings` is resolved once, from the case plus the user's overrides, and is what
a run records: ``settings.to_dict()`` is the settings part of ``/run_config`` (the record
adds what the run derives from them: network rule, plant description, grid sizes, software
versions) and :meth:`RunSettings.from_dict` of a recorded ``/run_config`` gives the same
settings back (resume = settings from the record). :class:`RunOutput` says where and what
a run writes; :class:`RunResult` is the run's report, ``to_dict()`` being ``report.json``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from tilt_optimizer.core.dpsork import DEFAULT_STEP
from tilt_optimizer.core.pattern import DEFAULT_WIDTH, WIDTH_METHODS
from tilt_optimizer.core.polish import default_polish_evals
from tilt_optimizer.experiments.cases import Case, CaseError, case_for_record, resolve_case

__all__ = ["RunSettings", "RunOutput", "RunResult", "SettingsError", "MAX_STEP", "METHODS", "WIDTH_METHODS",
           "OUTPUT_OPTIONS"]

#: the optimizers a run can use: DPSORK (the paper's, default), plain PSO (eq. 18) and
#: scipy's differential evolution, at the same particles, generations and bounds
METHODS = ("dpsork", "pso", "de")


#: the largest RK4 step h accepted. bench/study_step.py compares h = 0.25 ... 3 (RK4 leaves
#: its stability region near 3; the absorbing walls keep larger steps finite, and h = 1e300
#: overflows): 100 is far past any useful step and far below overflow.
MAX_STEP = 100.0


class SettingsError(ValueError):
    """Settings that cannot make a run (too few samples, a step that is not positive, ...)."""


@dataclass(frozen=True)
class RunSettings:
    """Everything that decides a run's numbers. Build with :meth:`resolve`.

    ``case``: the resolved :class:`Case`; ``samples`` N, ``particles``, ``generations`` and
    ``rk4_step`` h of DPSORK; ``random_draws`` random patterns in the baseline;
    ``baselines``: run random / LHS / Sobol / PSO too; ``width``: how each pattern's RBF
    width is chosen (``WIDTH_METHODS``; default the case's ``width``, else
    ``DEFAULT_WIDTH``); ``method``: the optimizer (``METHODS``); ``polish``: evaluations
    of the final CMA-ES polish of the best particle, the PSO baseline's too
    (:mod:`tilt_optimizer.core.polish`; 0: none, the field's default when the dataclass is
    built directly; :meth:`resolve` resolves ``None`` by
    :func:`~tilt_optimizer.core.polish.default_polish_evals`). The older
    ``optimize_spread=True`` of :meth:`resolve` is a deprecated alias of ``width="joint"``.
    """

    case: Case
    seed: int = 0
    samples: int = 0
    particles: int = 0
    generations: int = 0
    rk4_step: float = DEFAULT_STEP
    random_draws: int = 30
    baselines: bool = True
    width: str = DEFAULT_WIDTH
    method: str = "dpsork"
    polish: int = 0

    @classmethod
    def resolve(cls, case, *, seed: int = 0, samples=None, particles=None, generations=None, step=None,
                random_draws: int = 30, baselines: bool = True, width: str | None = None, method: str | None = None,
                optimize_spread: bool = False, bounds=None, grid=None, polish: int | None = None) -> "RunSettings":
        """Settings from a case (name, ``module:function`` or :class:`Case`) and overrides
        (None = the case's / Table 1's value; ``polish`` None = as many evaluations as the
        swarm's for a pattern of at most 64 coordinates, else none), checked before
        anything is written."""
        if optimize_spread:  # deprecated: the spread is a particle coordinate in "joint"
            if width not in (None, "joint"):
                raise SettingsError(f"--optimize-spread is the older name of --width joint; it cannot go with "
                                    f"--width {width}")
            width = "joint"
        if not isinstance(case, Case):
            case = resolve_case(case, bounds=bounds, grid=grid, samples=samples)
        width = width if width is not None else (case.width or DEFAULT_WIDTH)
        s = cls(case=case, seed=int(seed), width=str(width), method=str(method or "dpsork"),
                samples=int(case.n_samples if samples is None else samples),
                particles=int(case.n_particles if particles is None else particles),
                generations=int(case.generations if generations is None else generations),
                rk4_step=float(DEFAULT_STEP if step is None else step),
                random_draws=int(random_draws), baselines=bool(baselines))
        if polish is None:  # the pattern's coordinates: N x the inputs (the case's grid axes)
            polish = default_polish_evals(s.samples * len(case.grid_shape), s.particles * s.generations)
        s = s.replace(polish=_whole(polish, "--polish"))
        s.check()
        return s

    def check(self, input_dim: int | None = None, output_dim: int | None = None) -> None:
        """Raise :class:`SettingsError` for settings no run can use, and for a run whose
        estimated memory (:mod:`tilt_optimizer.run.memory`; inputs from the case's grid and
        one output where the plant is not built yet) is more than this machine has."""
        if self.particles < 1 or self.generations < 1:
            raise SettingsError(f"--particles and --generations must be at least 1 (got {self.particles} and "
                                f"{self.generations})")
        if input_dim is not None and self.samples < input_dim + 1:
            raise SettingsError(f"N = {self.samples} samples is too few for {input_dim} inputs: "
                                f"need at least {input_dim + 1}")
        if not (math.isfinite(self.rk4_step) and 0.0 < self.rk4_step <= MAX_STEP):
            raise SettingsError(f"--step (the RK4 step h) must be a finite number in (0, {MAX_STEP:g}], got "
                                f"{self.rk4_step!r}")
        if self.random_draws < 1:
            raise SettingsError("random_draws must be at least 1")
        if not isinstance(self.polish, int) or isinstance(self.polish, bool) or self.polish < 0:
            raise SettingsError(f"--polish (evaluations) must be a whole number >= 0, got {self.polish!r}")
        if 0 < self.polish < max(2, self.particles):
            raise SettingsError(f"--polish {self.polish} is less than one generation of {max(2, self.particles)} "
                                f"samples (the particles, at least 2): give 0 or at least that")
        if self.width not in WIDTH_METHODS:
            raise SettingsError(f"unknown width method {self.width!r} (--width); use one of {', '.join(WIDTH_METHODS)}")
        if self.method not in METHODS:
            raise SettingsError(f"unknown optimizer {self.method!r} (--method); use one of {', '.join(METHODS)}")
        if self.method == "de" and self.particles < 5:
            raise SettingsError(f"--method de needs at least 5 particles (its population), got {self.particles}")
        self._check_memory(input_dim, output_dim)

    def _check_memory(self, input_dim, output_dim) -> None:
        from .memory import available_bytes, estimate_run_bytes, format_bytes

        d = int(input_dim) if input_dim is not None else len(self.case.grid_shape)
        need = estimate_run_bytes(samples=self.samples, particles=self.particles, input_dim=d,
                                  output_dim=int(output_dim or 1), grid_shape=self.case.grid_shape,
                                  generations=self.generations,
                                  random_draws=self.random_draws if self.baselines else 0,
                                  max_neurons=self.case.max_neurons or max(1, self.samples - 1),
                                  width=self.width)
        have = available_bytes()
        if have is not None and need > have:
            draws, fewer = ((f" and {self.random_draws} random draws", " or random draws") if self.baselines
                            else ("", ""))
            raise SettingsError(
                f"N = {self.samples} samples, {self.particles} particles, {self.generations} generations{draws} "
                f"need about {format_bytes(need)} of memory (estimate, tilt_optimizer.run.memory); this machine "
                f"has {format_bytes(have)} available: use fewer samples or particles{fewer}")

    def to_dict(self) -> dict:
        """The settings as recorded in ``/run_config`` (JSON-ready)."""
        d = {"case": self.case.describe(), "seed": self.seed, "samples": self.samples,
             "particles": self.particles, "generations": self.generations, "rk4_step": self.rk4_step,
             "random_draws": self.random_draws, "baselines": self.baselines,
             "width": self.width, "method": self.method, "polish": self.polish}
        if self.case.spec:
            d["plant_spec"] = self.case.spec
        return d

    @classmethod
    def from_dict(cls, config: dict, *, named: str | None = None) -> "RunSettings":
        """The settings of a recorded ``/run_config``; ``named`` is the case the user typed
        (a record of a ``module:function`` plant needs it: only what the user names is
        imported, and a record of another case is refused with :class:`CaseError`).
        Records written before ``baselines`` was recorded (version 1 of tilt_optimizer
        0.1.0) get its default; records written before ``width``/``method`` were recorded
        ran the fixed rule with DPSORK and resume as such, records from before the polish
        without one; a record of the older
        ``optimize_spread`` extra run is refused (that option is now ``--width joint``)."""
        if not isinstance(config, dict):
            raise CaseError("the record's /run_config is not a JSON object")
        if config.get("optimize_spread") and "width" not in config:
            raise CaseError("the record is of a run with --optimize-spread from before learned widths (an extra "
                            "run this version no longer makes); start it again, with --width joint")
        case = case_for_record(config, named)
        try:
            s = cls(case=case, seed=int(config["seed"]), samples=int(config["samples"]),
                    particles=int(config["particles"]), generations=int(config["generations"]),
                    rk4_step=float(config["rk4_step"]), random_draws=int(config.get("random_draws", 30)),
                    baselines=bool(config.get("baselines", True)), width=str(config.get("width", "rule")),
                    method=str(config.get("method", "dpsork")),
                    polish=_whole(config.get("polish", 0), "the record's polish"))
        except (KeyError, TypeError, ValueError) as exc:  # SettingsError is a ValueError
            raise CaseError(f"the record's /run_config lacks or garbles a setting ({type(exc).__name__}: {exc})") \
                from None
        if s.width not in WIDTH_METHODS or s.method not in METHODS:
            raise CaseError(f"the record's /run_config names a width method {s.width!r} or optimizer {s.method!r} "
                            f"this version does not know")
        return s

    def replace(self, **changes) -> "RunSettings":
        return replace(self, **changes)


def _whole(value, what: str) -> int:
    """A whole number >= 0 (an int, or a float without a fraction), else SettingsError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value != int(value) or value < 0:
        raise SettingsError(f"{what} (evaluations) must be a whole number >= 0, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class RunOutput:
    """Where a run writes: ``folder`` (default ``runs/<case>_seed<S>_<time>``), refused if it
    holds files unless ``force``; ``write=False`` writes nothing; ``record`` the MCAP record;
    ``figures`` the PNGs. And how it runs, which changes no number: ``workers`` threads
    (None: :func:`tilt_optimizer.run.runner.default_workers`, 2 where two cores are there).
    The baselines are four tasks (PSO, the random draws in two halves, LHS + Sobol) that
    ``workers - 1`` helper threads take while the optimizer runs, and the optimizer's thread
    once it is done; each has its own random stream and the baselines their own copy of the
    problem's counters, so the report is the same for any ``workers``. The heavy array
    operations release the GIL; runs of a few seconds gain nothing."""

    folder: str | Path | None = None
    force: bool = False
    write: bool = True
    record: bool = True
    figures: bool = True
    workers: int | None = None


#: the run options that say what a run writes (RunOutput's fields), not what it computes
#: (RunSettings'): the optimizer node and the launcher split a run's options by them
OUTPUT_OPTIONS = ("figures", "record", "write")


@dataclass
class RunResult:
    """A finished run: ``report`` is the dict ``to_dict()`` gives (``report.json``); the
    attributes name its main numbers. ``scores`` holds the fitted networks
    (``optimized``, ``random``, ...), ``problem`` the PatternProblem (not serialized)."""

    report: dict
    scores: dict = field(default_factory=dict, repr=False)
    problem: object = field(default=None, repr=False)

    @property
    def mse(self) -> float:
        return self.report["optimized"]["mse"]

    @property
    def test_mse(self) -> float:
        return self.report["optimized"]["test_mse"]

    @property
    def run_dir(self) -> Path | None:
        d = self.report.get("run_dir")
        return Path(d) if d else None

    def to_dict(self) -> dict:
        return self.report

    def __getitem__(self, key):  # read like the report dict
        return self.report[key]

    def __contains__(self, key) -> bool:
        return key in self.report

    def get(self, key, default=None):
        return self.report.get(key, default)
