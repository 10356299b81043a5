"""The run recorder: what one run writes into its ``run.mcap`` (docs/records.md).

:class:`RunRecorder` has the hooks ``run_case`` calls (``config``, ``wrap_plant``,
``generation``, ``result``, ``close``); the file itself is written by
:class:`tilt_msgs_py.record.RecordWriter`. The chunk is flushed after every generation,
so a run killed part-way leaves every generation up to the last one readable.
"""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from tilt_model.plant import Plant
from tilt_msgs_py.conversions import network_fields
from tilt_msgs_py.jsonutil import dumps
from tilt_msgs_py.record import RECORD_FORMAT, RECORD_VERSION, RecordWriter, stamp_dict

__all__ = ["RunRecorder", "RecordingPlant", "STATE_ARRAYS"]

#: swarm-state arrays on /optimizer_state, in order
STATE_ARRAYS = ("positions", "velocities", "fitness", "pbest_x", "pbest_f", "gbest_x")


class _Delegating(Plant):
    """A plant that answers as ``wrapped`` does (names, bounds, description, checks)."""

    def __init__(self, plant: Plant):
        self.wrapped = plant
        self.name = plant.name
        self.description = getattr(plant, "description", "")
        self.inputs = plant.inputs
        self.outputs = plant.outputs
        self.max_batch = getattr(plant, "max_batch", Plant.max_batch)

    def __getattr__(self, item):  # anything else the wrapped plant offers
        if item in ("wrapped", "_recorder", "_recording"):
            raise AttributeError(item)
        return getattr(self.wrapped, item)

    def describe(self):
        return self.wrapped.describe()

    def validate_inputs(self, inputs, *, check_bounds=True):
        return self.wrapped.validate_inputs(inputs, check_bounds=check_bounds)

    def _evaluate(self, x):
        return self.wrapped._evaluate(x)


class RecordingPlant(_Delegating):
    """Delegates to the wrapped plant and records every batch it answers on /model_batches."""

    def __init__(self, plant: Plant, recorder: "RunRecorder"):
        super().__init__(plant)
        self._recorder = recorder

    def evaluate_batch(self, inputs, *, check_bounds=True):
        t0 = time.perf_counter()
        res = self.wrapped.evaluate_batch(inputs, check_bounds=check_bounds)
        t1 = time.perf_counter()
        self.record(inputs, res, t1 - t0)
        return res

    def record(self, inputs, res, eval_time: float) -> None:
        """Record one batch answered elsewhere (a :class:`DeferredPlant` of this plant)."""
        t1 = time.perf_counter()
        self._recorder._record_batch(inputs, res, eval_time)
        self._recorder.wall_overhead_s += time.perf_counter() - t1

    def deferred(self) -> "DeferredPlant":
        """A plant that answers like this one and keeps its batches until :meth:`DeferredPlant.flush`."""
        return DeferredPlant(self)


class DeferredPlant(_Delegating):
    """The wrapped plant's answers, recorded later: work beside the optimizer (the
    baselines' threads) keeps its batches here, and the run writes them after the
    optimizer's, task by task, so the record is the same for any number of threads and a
    record cut short holds only the optimizer's batches (a resumed run repeats the
    baselines from their start)."""

    def __init__(self, recording: RecordingPlant):
        super().__init__(recording.wrapped)
        self._recording = recording
        self.batches: list = []

    def evaluate_batch(self, inputs, *, check_bounds=True):
        t0 = time.perf_counter()
        res = self.wrapped.evaluate_batch(inputs, check_bounds=check_bounds)
        self.batches.append((np.array(inputs, dtype=float), res, time.perf_counter() - t0))
        return res

    def flush(self) -> None:
        """Record the kept batches, in the order they were answered."""
        for inputs, res, eval_time in self.batches:
            self._recording.record(inputs, res, eval_time)
        self.batches = []


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).ravel())


def _batch_msg(plant_name, inputs_vars, outputs_vars, X, Y, ok, eval_time, ns) -> dict:
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if X.ndim == 1:
        X = X[:, None]
    if Y.ndim == 1:
        Y = Y[:, None]
    return {
        "header": {"stamp": stamp_dict(ns), "frame_id": ""},
        "plant": str(plant_name),
        "input_names": [v.name for v in inputs_vars],
        "input_units": [v.unit for v in inputs_vars],
        "rows": int(X.shape[0]), "cols": int(X.shape[1]), "inputs": _f64(X),
        "output_names": [v.name for v in outputs_vars],
        "output_units": [v.unit for v in outputs_vars],
        "output_cols": int(Y.shape[1]) if Y.size else len(outputs_vars), "outputs": _f64(Y),
        "ok": np.asarray(ok, dtype=bool).ravel(),
        "eval_time": float(eval_time),
    }


def _locked(method):
    """Run ``method`` under the recorder's lock. The baselines' threads keep their batches
    (:class:`DeferredPlant`) and the optimizer's thread writes everything, so this is a
    guard for a caller that records from another thread, not a path the runner needs."""
    import functools

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)

    return wrapper


class RunRecorder:
    """Writes one run's ``run.mcap`` (the hooks ``tilt_optimizer.run.runner.run_case`` calls).

    ``resumed``: the object :func:`load_resume` gave for this run folder; the interrupted
    file is kept as ``run.interrupted.mcap`` (never overwritten: ``run.interrupted.1.mcap``
    ... if that exists) and the new file first re-writes the interrupted record's messages
    up to its last complete generation, so it again holds the run's whole history.
    """

    #: queries of at most this many points (the RK4 time response asks one point per
    #: stage) are coalesced into one ModelBatch of up to _COALESCE_ROWS points
    _SMALL = 4
    _COALESCE_ROWS = 4096

    def __init__(self, path, resumed=None):
        path = Path(path)
        self.path = path
        self.resumed = resumed
        self.interrupted_path = None
        if resumed is not None and path.exists():
            self.interrupted_path = _free_name(path.with_name(path.stem + ".interrupted.mcap"))
            os.replace(path, self.interrupted_path)
        self._lock = threading.RLock()
        self.writer = RecordWriter(path)
        self.t_open = self.writer.now()
        self._pending: list[tuple[str, Any, int]] = []  # before config()
        self._configured = False
        self._small: list = []  # coalesced single-point queries
        self._small_rows = 0
        self._small_time = 0.0
        self._small_t0 = 0
        self._plant = None
        self.case_name = ""
        self.seed = 0
        self.wall_overhead_s = 0.0

    # -- plant ------------------------------------------------------------------------
    def wrap_plant(self, plant):
        """``plant`` with every batch it answers recorded on /model_batches."""
        self._plant = plant
        return RecordingPlant(plant, self)

    @_locked
    def _record_batch(self, inputs, res, eval_time) -> None:
        X = np.asarray(inputs, dtype=float)
        if X.ndim == 1:
            X = X.reshape(-1, self._plant.input_dim)
        if X.shape[0] <= self._SMALL:
            if not self._small:
                self._small_t0 = self.writer.now()
            self._small.append((X.copy(), np.array(res.outputs, dtype=float), np.array(res.ok, dtype=bool)))
            self._small_rows += X.shape[0]
            self._small_time += eval_time
            if self._small_rows >= self._COALESCE_ROWS:
                self._flush_small()
            return
        self._flush_small()
        ns = self.writer.now()
        self._emit("/model_batches", _batch_msg(self._plant.name, self._plant.inputs, self._plant.outputs, X,
                                                res.outputs, res.ok, eval_time, ns), ns)

    def _flush_small(self) -> None:
        if not self._small:
            return
        X = np.concatenate([s[0] for s in self._small])
        Y = np.concatenate([s[1] for s in self._small])
        ok = np.concatenate([s[2] for s in self._small])
        ns = max(self._small_t0, self.writer.now() if self._configured else self._small_t0)
        msg = _batch_msg(self._plant.name, self._plant.inputs, self._plant.outputs, X, Y, ok, self._small_time, ns)
        self._small, self._small_rows, self._small_time = [], 0, 0.0
        self._emit("/model_batches", msg, ns)

    def _emit(self, topic, msg, ns) -> None:
        if not self._configured:
            self._pending.append((topic, msg, ns))
            return
        self.writer.write(topic, msg, ns)

    # -- hooks ------------------------------------------------------------------------
    @_locked
    def config(self, config: dict) -> None:
        t0 = time.perf_counter()
        self.case_name = str(config.get("case", {}).get("name", "")) if isinstance(config.get("case"), dict) \
            else str(config.get("case", ""))
        self.seed = int(config.get("seed", 0) or 0)
        payload = {"record_format": RECORD_FORMAT, "record_version": RECORD_VERSION}
        payload.update(config)
        old = self.resumed
        if old is not None:
            # the file the run resumed from: run.mcap, now renamed, or an older record that
            # --resume fell back to past a stub run.mcap (the stub is then the renamed one)
            source = Path(old.path)
            fell_back = source.resolve() != self.path.resolve()
            renamed = self.interrupted_path.name if self.interrupted_path else None
            payload["resumed"] = {"from_generation": int(old.state.generation),
                                  "interrupted_file": source.name if fell_back else renamed}
            if fell_back and renamed:
                payload["resumed"]["stub_set_aside"] = renamed
            ns = old.config_log_time or self.t_open
        else:
            ns = self.t_open
        msg = {"header": {"stamp": stamp_dict(ns), "frame_id": ""}, "json": dumps(payload)}
        self.writer.write("/run_config", msg, ns)
        self._configured = True
        if old is not None:
            # the interrupted record's history, verbatim; this process's re-evaluation of
            # the validation grid and test set (identical) is not written twice
            for topic, tname, lt, data in old.raw_messages:
                self.writer.write_raw(topic, data, lt, type_name=tname)
            self._pending = []
        else:
            for topic, msg_, ns_ in self._pending:
                self.writer.write(topic, msg_, ns_)
            self._pending = []
        self.writer.flush()
        self.wall_overhead_s += time.perf_counter() - t0

    @_locked
    def generation(self, gen: int, info: dict) -> None:
        t0 = time.perf_counter()
        self._flush_small()
        state = info["state"]
        ns = self.writer.now()
        pattern = np.asarray(info.get("elite_pattern"), dtype=float)
        if pattern.ndim == 1:
            pattern = pattern[:, None]
        P, D = np.shape(state.positions)
        arrays = [np.asarray(getattr(state, k), dtype=np.float64) for k in STATE_ARRAYS]
        dims = []
        for k, a in zip(STATE_ARRAYS, arrays):
            rows = a.shape[0] if a.ndim else 1
            dims.append({"label": k, "size": int(rows), "stride": int(a.size)})
        dims.append({"label": "gbest_f", "size": 1, "stride": 1})
        data = np.concatenate([a.ravel() for a in arrays] + [np.array([float(state.gbest_f)])])
        extra = {"generation": int(state.generation), "particles": int(P), "dimension": int(D),
                 "rng_state": state.rng_state}
        msg = {
            "header": {"stamp": stamp_dict(ns), "frame_id": ""},
            "case_name": self.case_name,
            "seed": int(self.seed) & 0xFFFFFFFF,
            "generation": int(gen),
            "elite_fitness": float(info["elite_mse"]),
            "mean_fitness": float(info["mean_mse"]),
            "input_names": [v.name for v in self._plant.inputs] if self._plant is not None else [],
            "input_units": [v.unit for v in self._plant.inputs] if self._plant is not None else [],
            "rows": int(pattern.shape[0]), "cols": int(pattern.shape[1]),
            "elite_pattern": _f64(pattern),
            "evaluations": int(info.get("evaluations", 0)),
            "wall_time": float(info.get("wall_s", 0.0)),
            "info_json": dumps(extra),
        }
        self.writer.write("/optimizer_progress", msg, ns)
        # the swarm state after the progress of the same generation: a generation is
        # complete (resumable) once its state message is in the file
        self.writer.write("/optimizer_state", {"layout": {"dim": dims, "data_offset": 0}, "data": data}, self.writer.now())
        self.writer.flush()
        self.wall_overhead_s += time.perf_counter() - t0

    @_locked
    def result(self, report: dict, scores: dict | None = None, problem=None, time_response=None) -> None:
        t0 = time.perf_counter()
        self._flush_small()
        scores = scores or {}
        best = scores.get("optimized")
        plant = self._plant
        if problem is not None and plant is not None:
            ns = self.writer.now()
            self.writer.write("/validation_grid", _batch_msg(
                plant.name, plant.inputs, plant.outputs, problem.grid, problem.grid_truth,
                np.ones(problem.grid.shape[0], bool), 0.0, ns), ns)
            if best is not None and getattr(best, "grid_prediction", None) is not None:
                ns = self.writer.now()
                self.writer.write("/validation_prediction", _batch_msg(
                    "network:optimized", plant.inputs, plant.outputs, problem.grid, best.grid_prediction,
                    np.ones(problem.grid.shape[0], bool), 0.0, ns), ns)
        if best is not None and getattr(best, "network", None) is not None:
            ns = self.writer.now()
            d = network_fields(best.network, "optimized")
            d["header"] = {"stamp": stamp_dict(ns), "frame_id": ""}
            self.writer.write("/network", d, ns)
        if time_response is not None:
            labels = [k for k in time_response if k not in ("t_s", "rms_error")]
            names = plant.input_names if plant is not None else []
            t = np.asarray(time_response["t_s"], dtype=float)
            cols = [t[:, None]] + [np.asarray(time_response[k], dtype=float).reshape(t.size, -1) for k in labels]
            M = np.concatenate(cols, axis=1)
            colnames = ["t_s"] + [f"{k}.{n}" for k in labels
                                  for n in (names or [f"x{j}" for j in range(cols[1].shape[1])])]
            ns = self.writer.now()
            self.writer.write("/time_history", {"layout": {"dim": [
                {"label": "time", "size": int(M.shape[0]), "stride": int(M.size)},
                {"label": ",".join(colnames), "size": int(M.shape[1]), "stride": int(M.shape[1])}],
                "data_offset": 0}, "data": M.ravel()}, ns)
        ns = self.writer.now()
        self.writer.write("/run_result", {"header": {"stamp": stamp_dict(ns), "frame_id": ""}, "success": True,
                                          "error": "", "run_dir": str(report.get("run_dir") or ""),
                                          "json": dumps(report)}, ns)
        self.writer.flush()
        self.wall_overhead_s += time.perf_counter() - t0

    @_locked
    def abandon(self) -> None:
        """Undo a resume that failed before any new generation: the new file goes, and the
        record that was ``run.mcap`` before this attempt is put back in its place."""
        self.writer.close()
        if self.interrupted_path is not None and self.interrupted_path.exists():
            os.replace(self.interrupted_path, self.path)
            self.interrupted_path = None

    @_locked
    def close(self) -> None:
        if self._pending and not self._configured:  # never configured: keep what we have
            for topic, msg, ns in self._pending:
                self.writer.write(topic, msg, ns)
            self._pending = []
        self._flush_small()
        self.writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _free_name(p: Path) -> Path:
    if not p.exists():
        return p
    i = 1
    while True:
        q = p.with_name(p.name.replace(".interrupted.mcap", f".interrupted.{i}.mcap"))
        if not q.exists():
            return q
        i += 1


