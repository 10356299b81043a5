"""Resume: a run that was cut short continues from its record (``--resume RUN_DIR``).

Resume = settings from the record (:meth:`RunSettings.from_dict` of its ``/run_config``),
the swarm state of its last complete generation, and the history before it. The case is
the one the user names; a record of another case or plant is refused, and nothing the
record names is ever imported. A damaged record (a chunk whose CRC does not match) is
refused; a record newer than this suite reads is refused naming its version.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tilt_msgs_py.record import (ALIASES, RECORD_VERSION, RecordError, RecordHoldsNothing, RecordWarning, RunRecord,
                                 read_run)
from tilt_optimizer.core.dpsork import SwarmState

from .recorder import STATE_ARRAYS
from .runner import RunFolderError, run_case, run_files
from .settings import RunOutput, RunResult, RunSettings

__all__ = ["Resumed", "load_resume", "resume_run"]


@dataclass
class Resumed:
    """What a killed run's record gives for ``--resume`` (see :func:`load_resume`)."""

    config: dict
    state: SwarmState
    elite_mse: np.ndarray
    mean_mse: np.ndarray
    path: Path
    config_log_time: int | None
    raw_messages: list  # (topic, type, log_time, data) up to the last complete generation
    record: RunRecord | None = None
    passed_over: str | None = None  # why run.mcap was not the record resumed from (a stub), if it was not


class _NothingToResume(RecordError):
    """The record holds no complete generation: empty, cut inside its header or before
    any channel, or stopped before its first generation (a stub). ``why``: the short reason."""

    def __init__(self, message: str, why: str = ""):
        super().__init__(message)
        self.why = why or message


def _resumable(path: Path):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RecordWarning)
            rec = read_run(path, keep_raw=True)
    except RecordHoldsNothing as exc:  # empty, cut in its header or before its first channel
        raise _NothingToResume(f"cannot resume from {path}: {exc}; the run stopped before its first "
                               f"generation was recorded, so start it again (--force replaces it)",
                               why=str(exc)) from None
    if rec.damaged is not None:
        raise RecordError(f"cannot resume from {path}: the record is damaged in {rec.damaged}")
    if rec.config is None:
        raise RecordError(f"cannot resume from {path}: it has no readable /run_config")
    done = [g for g, s in rec.states.items() if s.get("complete")]
    if not done:
        raise _NothingToResume(f"cannot resume from {path}: no complete generation recorded (state and "
                               f"progress); start the run again (--force replaces it)",
                               why="no complete generation recorded")
    gens = rec.config.get("generations") if isinstance(rec.config, dict) else None
    if not (isinstance(gens, int) and gens >= 1):
        raise RecordError(f"cannot resume from {path}: its /run_config gives no number of generations "
                          f"({gens!r}); the record is damaged or not this suite's")
    # (a generation outside 1..gens makes read_run mark the record damaged, refused above)
    return rec, done


def _swarm_state(s: dict, config: dict, path: Path, g: int) -> SwarmState:
    """The recorded swarm state of generation ``g``, checked field by field: a damaged or
    crafted state is refused naming the field, never handed to the optimizer."""
    def bad(field: str, why: str):
        return RecordError(f"cannot resume from {path}: the swarm state of generation {g} is damaged: "
                           f"{field} {why}")

    for key in (*STATE_ARRAYS, "gbest_f"):
        if key not in s:
            raise bad(key, "is missing")
    positions = np.asarray(s["positions"], dtype=float)
    if positions.ndim != 2 or not positions.size:
        raise bad("positions", f"has shape {positions.shape}, not (particles, dimension)")
    P, D = positions.shape
    particles = config.get("particles")
    if isinstance(particles, int) and particles != P:
        raise bad("positions", f"holds {P} particles, the run has {particles}")
    generations = config.get("generations")
    if isinstance(generations, int) and not 1 <= g <= generations:
        raise bad("generation", f"{g} is outside the run's 1..{generations}")
    want = {"positions": (P, D), "velocities": (P, D), "pbest_x": (P, D), "fitness": (P,), "pbest_f": (P,),
            "gbest_x": (D,), "gbest_f": (1,)}
    arrays = {}
    for key, shape in want.items():
        a = np.asarray(s[key], dtype=float)
        a = a.reshape(shape) if a.size == int(np.prod(shape)) else a
        if a.shape != shape:
            raise bad(key, f"has shape {a.shape}, the positions' {P} x {D} swarm needs {shape}")
        arrays[key] = a.copy()
    for key in ("positions", "pbest_x", "gbest_x"):  # unit coordinates inside the box
        a = arrays[key]
        if not (np.all(np.isfinite(a)) and a.min() >= 0.0 and a.max() <= 1.0):
            raise bad(key, "has values outside the box [0, 1] (or not finite)")
    if not np.all(np.isfinite(arrays["velocities"])):
        raise bad("velocities", "has values that are not finite")
    for key in ("fitness", "pbest_f", "gbest_f"):  # +inf marks a failed particle; NaN never occurs
        if np.any(np.isnan(arrays[key])) or np.any(arrays[key] < 0):
            raise bad(key, "has NaN or negative MSE values")
    rng_state = s.get("rng_state")
    try:
        np.random.default_rng().bit_generator.state = rng_state
    except Exception as exc:  # noqa: BLE001 - any malformed generator state
        raise bad("rng_state", f"is not a numpy bit-generator state ({type(exc).__name__}: {exc})") from None
    return SwarmState(generation=g, positions=arrays["positions"], velocities=arrays["velocities"],
                      fitness=arrays["fitness"], pbest_x=arrays["pbest_x"], pbest_f=arrays["pbest_f"],
                      gbest_x=arrays["gbest_x"], gbest_f=float(arrays["gbest_f"][0]), rng_state=rng_state)


def load_resume(run_dir) -> Resumed:
    """Read ``RUN_DIR/run.mcap`` of a killed run for ``tiltrotor optimize --resume``.

    ``state`` is the swarm after the last generation whose state and progress are both in
    the record; ``elite_mse``/``mean_mse`` are generations 1..state.generation.
    """
    run_dir = Path(run_dir)
    path = run_dir / "run.mcap" if run_dir.is_dir() else run_dir
    if not path.exists():
        raise RecordError(f"cannot resume: {path} does not exist (was the run recorded?)")
    # A resume that was itself killed before its first generation leaves a stub run.mcap
    # beside the record it came from (run.interrupted*.mcap): fall back to the newest of
    # those that holds a complete generation, so no recorded progress is ever out of reach.
    # A damaged or foreign run.mcap is never passed over for an older record: only one that
    # holds nothing to resume (a stub) is.
    candidates = [path] + sorted(path.parent.glob(path.stem + ".interrupted*.mcap"),
                                 key=lambda p: p.stat().st_mtime, reverse=True)
    errors = []
    for i, cand in enumerate(candidates):
        try:
            rec, done = _resumable(cand)
        except RecordError as exc:
            if i == 0 and not isinstance(exc, _NothingToResume):
                older = f"; older records beside it: {', '.join(p.name for p in candidates[1:])}" \
                    if len(candidates) > 1 else ""
                raise RecordError(f"{exc}{older}") from None
            errors.append(exc)
            continue
        path = cand
        break
    else:
        if len(errors) == 1:
            raise errors[0]
        raise RecordError("; ".join(str(e) for e in errors))  # each record tried, and why not
    passed_over = (f"{candidates[0]} holds nothing to resume ({errors[0].why})"
                   if path != candidates[0] else None)
    if isinstance(rec.config, dict) and rec.config.get("method") == "de":
        raise RecordError(f"cannot resume from {path}: a run with --method de (scipy's differential_evolution) "
                          f"cannot continue from a recorded generation; start it again")
    g = max(done)
    s = rec.states[g]
    prog = [p for p in rec.progress if p["generation"] <= g]
    if len(prog) != g or any(p["generation"] != i + 1 for i, p in enumerate(prog)):
        raise RecordError(f"cannot resume from {path}: generations 1..{g} are not all recorded")
    state = _swarm_state(s, rec.config, path, g)
    cut = s["log_time"]
    raw = [m for m in rec.raw if m[2] <= cut and ALIASES.get(m[0], m[0]) != "/run_config"]
    return Resumed(
        config=rec.config,
        state=state,
        elite_mse=np.array([p["elite_mse"] for p in prog], dtype=float),
        mean_mse=np.array([p["mean_mse"] for p in prog], dtype=float),
        path=path,
        config_log_time=rec.config_log_time,
        raw_messages=raw,
        record=rec,
        passed_over=passed_over,
    )


def resume_run(run_dir, case: str | None, *, model=None, progress=None, figures: bool = True,
               record: bool = True, workers: int | None = None) -> RunResult:
    """Continue the run recorded in ``run_dir`` (cut short) to the result an uninterrupted
    run with the same settings gives. ``case`` is what the user names (a case or the same
    ``module:function``); the record decides every setting."""
    resumed = load_resume(run_dir)
    folder = Path(run_dir) if Path(run_dir).is_dir() else Path(run_dir).parent
    if resumed.record is not None and resumed.record.result is not None:
        # A finished record: refused, unless files of the run are missing (a run killed
        # between its record's result and its files, by a suite older than the one that
        # writes every file first; or files deleted since): then the run is finished again
        # from its last generation, which gives the same numbers and every file.
        missing = [f for f in run_files(resumed.record.result) if not (folder / f).exists()]
        if not missing:
            raise RunFolderError(f"{run_dir} holds a finished run (its record has the result and every file); "
                                 f"--resume continues only a run that was cut short")
    version = resumed.record.record_version if resumed.record is not None else None
    if version is not None and not (isinstance(version, int) and 1 <= version <= RECORD_VERSION):
        raise RecordError(f"cannot resume from {run_dir}: run-record version {version!r} is not one this suite "
                          f"resumes (1..{RECORD_VERSION})")
    settings = RunSettings.from_dict(resumed.config, named=case)
    _check_same_plant(resumed, settings, model)
    _warn_other_pycma(resumed.config, settings.polish)
    out = RunOutput(folder=folder, force=True, record=record, figures=figures, workers=workers)
    return run_case(settings, out, model=model, progress=progress, resumed=resumed)


def _check_same_plant(resumed: Resumed, settings: RunSettings, model) -> None:
    """The plant must give the record's first model batch (the run's validation grid) again:
    a ``module:function`` plant edited since the run (or another model) would otherwise
    continue the swarm on other values and mix two plants in one record. Refused naming
    how many values differ and by how much."""
    batches = resumed.record.batches if resumed.record is not None else []
    if not batches or not len(batches[0]["inputs"]):
        return
    plant = model if model is not None else settings.case.plant()
    X, truth = np.asarray(batches[0]["inputs"], dtype=float), np.asarray(batches[0]["outputs"], dtype=float)
    if X.shape[1] != plant.input_dim or truth.shape[1] != plant.output_dim:
        raise RecordError(f"cannot resume from {resumed.path}: its model batches have {X.shape[1]} inputs and "
                          f"{truth.shape[1]} outputs, the plant {plant.input_dim} and {plant.output_dim}")
    now = plant.evaluate_batch(X, check_bounds=False).outputs
    same = np.isclose(now, truth, rtol=1e-9, atol=1e-12) | (np.isnan(now) & np.isnan(truth))
    if not same.all():
        failed = int(np.sum(np.isnan(now) != np.isnan(truth)))  # answered once, not now (or the reverse)
        diff = np.abs(now - truth)[~same & ~np.isnan(now) & ~np.isnan(truth)]
        by = f", by up to {float(diff.max()):.3g}" if diff.size else ""
        also = f"; {failed} answered in the record and not now, or the reverse" if failed else ""
        raise RecordError(f"cannot resume from {resumed.path}: the plant gives other values than the recorded "
                          f"ones on the run's first model batch ({int((~same).sum())} of {same.size} "
                          f"differ{by}{also}): it changed since the run, and resuming would mix two "
                          f"plants in one record; start the run again (--force replaces it)")


def _warn_other_pycma(config: dict, polish: int) -> None:
    """A resumed run polishes with the installed pycma: another version than the record's
    samples otherwise, so the polish's numbers may differ from the uninterrupted run's."""
    recorded = (config.get("software") or {}).get("cma") if isinstance(config, dict) else None
    if not polish or recorded is None:
        return
    import cma

    if str(recorded) != cma.__version__:
        warnings.warn(f"the record was polished with pycma {recorded}, this suite has {cma.__version__}: the "
                      f"resumed run's polish may give other numbers than the uninterrupted run", stacklevel=2)
