"""The MCAP run record: what a run writes (``run.mcap``) and how the suite reads it back.

One run, one MCAP file (ROS 2 profile, ``ros2msg`` schemas, CDR messages, zstd chunks), in
the embedded path and the ROS path alike, readable by ``ros2 bag info/play`` (Jazzy opens a
bare .mcap), Foxglove, the ``mcap`` CLI and the ``mcap``/``mcap-ros2-support`` libraries.
Topics and types (docs/records.md):

==========================  ====================================  ===========================
topic                       type                                  when
==========================  ====================================  ===========================
/run_config                 tilt_interfaces/msg/RunConfig         first message; JSON config
/model_batches              tilt_interfaces/msg/ModelBatch        every model query + answer
/optimizer_progress         tilt_interfaces/msg/OptimizerProgress every generation
/optimizer_state            std_msgs/msg/Float64MultiArray        every generation (resume)
/validation_grid            tilt_interfaces/msg/ModelBatch        end: grid and its truth
/validation_prediction      tilt_interfaces/msg/ModelBatch        end: optimized net on grid
/network                    tilt_interfaces/msg/NetworkDescription end: optimized network
/time_history               std_msgs/msg/Float64MultiArray        end, simulations only
/run_result                 tilt_interfaces/msg/RunResult         last message; JSON report
==========================  ====================================  ===========================

The topic names are the ROS nodes' own (``model_batches``, ``optimizer_progress``,
``network``, ``run_config``, ``run_result``), so ``ros2 bag record -s mcap`` of those topics
gives a file :func:`read_run` reads too.

Writing: messages are encoded to CDR here from the schema text (numpy for the big
arrays, so recording stays cheap; byte-identical to mcap-ros2-support's encoder, see
tests/test_record.py) and written with :class:`mcap.writer.Writer`. The chunk is flushed
after every generation, so a run killed part-way leaves every generation up to the last
one readable. Reading decodes through ``mcap_ros2.decoder.DecoderFactory`` with
:class:`mcap.stream_reader.StreamReader`, which also reads a file cut short.
"""
from __future__ import annotations

import json
import os
import re
import struct
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "RECORD_FORMAT",
    "RECORD_VERSION",
    "TOPICS",
    "RecordError",
    "RecordWarning",
    "RecordWriter",
    "RunRecorder",
    "RunRecord",
    "read_run",
    "load_resume",
    "Resumed",
    "msg_to_dict",
]

RECORD_FORMAT = "tilt-run-record"
RECORD_VERSION = 1

TOPICS = {
    "/run_config": "tilt_interfaces/msg/RunConfig",
    "/model_batches": "tilt_interfaces/msg/ModelBatch",
    "/optimizer_progress": "tilt_interfaces/msg/OptimizerProgress",
    "/optimizer_state": "std_msgs/msg/Float64MultiArray",
    "/validation_grid": "tilt_interfaces/msg/ModelBatch",
    "/validation_prediction": "tilt_interfaces/msg/ModelBatch",
    "/network": "tilt_interfaces/msg/NetworkDescription",
    "/time_history": "std_msgs/msg/Float64MultiArray",
    "/run_result": "tilt_interfaces/msg/RunResult",
}
#: older/alternative spellings a recording may use for the same data
_ALIASES = {
    "/model/batches": "/model_batches",
    "/run/config": "/run_config",
    "/run/result": "/run_result",
    "/optimizer/progress": "/optimizer_progress",
    "/optimizer/state": "/optimizer_state",
}
#: swarm-state arrays on /optimizer_state, in order
_STATE_ARRAYS = ("positions", "velocities", "fitness", "pbest_x", "pbest_f", "gbest_x")


class RecordError(ValueError):
    """A file that is not a readable run record (empty, foreign, newer version, missing)."""


class RecordWarning(UserWarning):
    """A run record read with problems (cut short, unknown schema): what is readable is used."""


# ============================================================================ definitions
# Standard ROS 2 Jazzy texts of the std_msgs types the record uses that are not in
# tilt_msgs_py.definitions' embedded set (used when no ROS share folder is installed).
_STD_TEXTS = {
    "std_msgs/msg/Float64MultiArray": """\
# This was originally provided as an example message.
# It is deprecated as of Foxy
# It is recommended to create your own semantically meaningful message.
# However if you would like to continue using this please use the equivalent in example_msgs.

# Please look at the MultiArrayLayout message definition for
# documentation on all multiarrays.

MultiArrayLayout  layout        # specification of data layout
float64[]         data          # array of data
""",
    "std_msgs/msg/MultiArrayLayout": """\
# This was originally provided as an example message.
# It is deprecated as of Foxy
# It is recommended to create your own semantically meaningful message.
# However if you would like to continue using this please use the equivalent in example_msgs.

# The multiarray declares a generic multi-dimensional array of a
# particular data type.  Dimensions are ordered from outer most
# to inner most.
#
# Accessors should ALWAYS be written in terms of dimension stride
# and specified outer-most dimension first.
#
# multiarray(i,j,k) = data[data_offset + dim_stride[1]*i + dim_stride[2]*j + k]
#
# A standard, 3-channel 640x480 image with interleaved color channels
# would be specified as:
#
# dim[0].label  = "height"
# dim[0].size   = 480
# dim[0].stride = 3*640*480 = 921600  (note dim[0] stride is just size of image)
# dim[1].label  = "width"
# dim[1].size   = 640
# dim[1].stride = 3*640 = 1920
# dim[2].label  = "channel"
# dim[2].size   = 3
# dim[2].stride = 3
#
# multiarray(i,j,k) refers to the ith row, jth column, and kth channel.

MultiArrayDimension[] dim # Array of dimension properties
uint32 data_offset        # padding elements at front of data
""",
    "std_msgs/msg/MultiArrayDimension": """\
# This was originally provided as an example message.
# It is deprecated as of Foxy
# It is recommended to create your own semantically meaningful message.
# However if you would like to continue using this please use the equivalent in example_msgs.

string label   # label of given dimension
uint32 size    # size of given dimension (in type units)
uint32 stride  # stride of given dimension
""",
}
_SEP = "=" * 80


def _msgdef(type_name: str) -> str:
    """Full ros2msg text (with dependencies) of a type the record writes."""
    if type_name.startswith("std_msgs/msg/") and type_name in _STD_TEXTS:
        try:  # an installed ROS share folder wins
            from .definitions import msgdef

            return msgdef(type_name)
        except Exception:  # noqa: BLE001 - not installed: the embedded Jazzy texts
            parts = [_STD_TEXTS[type_name].rstrip("\n")]
            deps = {"std_msgs/msg/Float64MultiArray": ["std_msgs/msg/MultiArrayLayout",
                                                       "std_msgs/msg/MultiArrayDimension"],
                    "std_msgs/msg/MultiArrayLayout": ["std_msgs/msg/MultiArrayDimension"]}.get(type_name, [])
            for d in deps:
                parts.append(f"{_SEP}\nMSG: {d.replace('/msg/', '/')}\n{_STD_TEXTS[d].rstrip(chr(10))}")
            return "\n".join(parts) + "\n"
    from .definitions import msgdef

    return msgdef(type_name)


# ============================================================================ CDR encoding
_PRIM = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("b", 1), "uint8": ("B", 1), "int8": ("b", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4),
    "int64": ("q", 8), "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
_NP = {"?": np.bool_, "B": np.uint8, "b": np.int8, "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4",
       "q": "<i8", "Q": "<u8", "f": "<f4", "d": "<f8"}
_LINE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_/]*)(<=\d+)?(\[(<=)?(\d*)\])?\s+([A-Za-z][A-Za-z0-9_]*)(\s*=.*)?")


def _parse_msgdef(name: str, text: str) -> dict[str, list[tuple[str, str, str | None, int]]]:
    """``{type: [(field_type, field_name, array_kind, fixed_size)]}`` from a ros2msg text.

    array_kind: None (scalar), "seq" (unbounded or bounded sequence), "fixed".
    """
    types: dict[str, list] = {}
    cur = _short(name)
    lines: list[str] = []
    blocks = []
    for raw in text.splitlines():
        if raw.strip() == _SEP:
            blocks.append((cur, lines))
            cur, lines = None, []
            continue
        if cur is None and raw.startswith("MSG: "):
            cur = _short(raw[5:].strip())
            continue
        lines.append(raw)
    blocks.append((cur, lines))
    for tname, body in blocks:
        if tname is None:
            continue
        tpkg = tname.split("/")[0]
        fields = []
        for raw in body:
            line = raw.split("#", 1)[0]
            if not line.strip():
                continue
            m = _LINE.match(line)
            if not m:
                raise RecordError(f"schema {name}: cannot parse line {raw!r}")
            ftype, _bound, arr, _le, size, fname, rest = m.groups()
            if rest and rest.strip().startswith("=") and fname.isupper():
                continue  # a constant
            if ftype not in _PRIM and ftype not in ("string", "wstring"):
                if "/" not in ftype:
                    ftype = "std_msgs/Header" if ftype == "Header" else f"{tpkg}/{ftype}"
                ftype = _short(ftype)
            kind = None if arr is None else ("fixed" if size and not _le else "seq")
            fields.append((ftype, fname, kind, int(size) if kind == "fixed" else 0))
        types[tname] = fields
    return types


def _short(t: str) -> str:
    parts = t.strip().split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) >= 2 else t.strip()


class _Encoder:
    """CDR (XCDR1, little endian) encoder for one schema; numpy for primitive arrays."""

    def __init__(self, name: str, text: str):
        self.types = _parse_msgdef(name, text)
        self.root = _short(name)
        if self.root not in self.types:
            raise RecordError(f"schema {name}: no definition for its own type")

    def encode(self, msg) -> bytes:
        out = bytearray(b"\x00\x01\x00\x00")
        self._struct(out, self.root, msg)
        return bytes(out)

    @staticmethod
    def _get(msg, name):
        if isinstance(msg, dict):
            return msg.get(name)
        return getattr(msg, name, None)

    @staticmethod
    def _align(out: bytearray, n: int) -> None:
        pad = (-(len(out) - 4)) % n
        if pad:
            out += b"\x00" * pad

    def _string(self, out, v) -> None:
        data = (v or "").encode("utf-8") if not isinstance(v, bytes) else v
        self._align(out, 4)
        out += struct.pack("<I", len(data) + 1)
        out += data
        out += b"\x00"

    def _scalar(self, out, ftype, v) -> None:
        if ftype in ("string", "wstring"):
            self._string(out, v)
            return
        if ftype in _PRIM:
            code, size = _PRIM[ftype]
            self._align(out, size)
            if v is None:
                v = False if code == "?" else 0
            out += struct.pack("<" + code, bool(v) if code == "?" else (float(v) if code in "fd" else int(v)))
            return
        self._struct(out, ftype, v if v is not None else {})

    def _struct(self, out, tname, msg) -> None:
        fields = self.types.get(tname)
        if fields is None:
            raise RecordError(f"schema {self.root}: no definition for {tname}")
        if not fields:  # an empty message is one uint8 in CDR
            out += b"\x00"
            return
        for ftype, fname, kind, size in fields:
            v = self._get(msg, fname)
            if kind is None:
                self._scalar(out, ftype, v)
                continue
            seq = [] if v is None else v
            n = len(seq)
            if kind == "seq":
                self._align(out, 4)
                out += struct.pack("<I", n)
            elif n != size:
                raise RecordError(f"{tname}.{fname}: want {size} elements, got {n}")
            if ftype in _PRIM:
                code, esize = _PRIM[ftype]
                if n:
                    self._align(out, esize)
                    out += np.ascontiguousarray(np.asarray(seq).ravel(), dtype=_NP[code]).tobytes()
            else:
                for item in seq:
                    self._scalar(out, ftype, item)


def msg_to_dict(msg) -> Any:
    """A generated rclpy message (or anything with ``get_fields_and_field_types``) as dicts."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {k: msg_to_dict(getattr(msg, k)) for k in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)):
        return [msg_to_dict(v) for v in msg]
    return msg


# ============================================================================ writer
def _stamp(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


class RecordWriter:
    """MCAP writer of the suite's topics (ROS 2 profile, ros2msg schemas, zstd chunks).

    ``write(topic, msg, log_time=None)``: ``msg`` is a dict (or object) with the type's
    fields; log times are made strictly increasing. Used by :class:`RunRecorder` and by
    the ROS recorder node, so both paths write the same file.
    """

    def __init__(self, path, *, chunk_size: int = 4 * 1024 * 1024, types: dict[str, str] | None = None):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self._fh = open(self.path, "wb")
        self._w = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._w.start(profile="ros2", library=f"tilt_msgs_py.record/{RECORD_VERSION}")
        self._types = dict(TOPICS, **(types or {}))
        self._schemas: dict[str, int] = {}
        self._encoders: dict[str, _Encoder] = {}
        self._channels: dict[str, int] = {}
        self._last = 0
        self._closed = False
        self.count = 0

    def now(self) -> int:
        """A log time (ns since the epoch), strictly after every one written so far."""
        return max(time.time_ns(), self._last + 1)

    def _channel(self, topic: str, type_name: str | None = None) -> tuple[int, str]:
        if topic in self._channels:
            return self._channels[topic], self._types[topic]
        tname = type_name or self._types.get(topic)
        if tname is None:
            raise RecordError(f"topic {topic!r} has no message type; pass type_name")
        self._types[topic] = tname
        if tname not in self._schemas:
            text = _msgdef(tname)
            self._schemas[tname] = self._w.register_schema(name=tname, encoding="ros2msg", data=text.encode())
            self._encoders[tname] = _Encoder(tname, text)
        cid = self._w.register_channel(topic=topic, message_encoding="cdr", schema_id=self._schemas[tname],
                                       metadata={})
        self._channels[topic] = cid
        return cid, tname

    def write(self, topic: str, msg, log_time: int | None = None, *, type_name: str | None = None,
              publish_time: int | None = None) -> int:
        cid, tname = self._channel(topic, type_name)
        return self.write_raw(topic, self._encoders[tname].encode(msg), log_time, publish_time=publish_time)

    def write_raw(self, topic: str, data: bytes, log_time: int | None = None, *, type_name: str | None = None,
                  publish_time: int | None = None) -> int:
        """Write an already CDR-encoded message (a copy from another record, a ROS message)."""
        cid, _ = self._channel(topic, type_name)
        t = self.now() if log_time is None else max(int(log_time), self._last + 1)
        self._w.add_message(channel_id=cid, log_time=t, publish_time=publish_time if publish_time else t,
                            sequence=self.count, data=data)
        self._last = t
        self.count += 1
        return t

    def flush(self) -> None:
        """End the chunk in progress and push it to the file (readable after a SIGKILL)."""
        self._w.flush()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._w.finish()
            finally:
                self._fh.close()


# ============================================================================ recorder
def _dumps(obj) -> str:
    from .jsonutil import dumps

    return dumps(obj)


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
        "header": {"stamp": _stamp(ns), "frame_id": ""},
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


class RunRecorder:
    """Writes one run's ``run.mcap`` (the hooks ``tilt_optimizer.run.run_case`` calls).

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
        from tilt_model.plant import Plant

        rec = self

        class RecordingPlant(Plant):
            """Delegates to the wrapped plant and records every batch on /model_batches."""

            name = plant.name
            description = getattr(plant, "description", "")
            inputs = plant.inputs
            outputs = plant.outputs
            max_batch = getattr(plant, "max_batch", Plant.max_batch)

            def __init__(self):
                self.wrapped = plant

            def __getattr__(self, item):  # anything else the wrapped plant offers
                return getattr(self.wrapped, item)

            def describe(self):
                return plant.describe()

            def validate_inputs(self, inputs, *, check_bounds=True):
                return plant.validate_inputs(inputs, check_bounds=check_bounds)

            def _evaluate(self, x):
                return plant._evaluate(x)

            def evaluate_batch(self, inputs, *, check_bounds=True):
                t0 = time.perf_counter()
                res = plant.evaluate_batch(inputs, check_bounds=check_bounds)
                t1 = time.perf_counter()
                rec._record_batch(inputs, res, t1 - t0)
                rec.wall_overhead_s += time.perf_counter() - t1
                return res

        self._plant = plant
        return RecordingPlant()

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
    def config(self, config: dict) -> None:
        t0 = time.perf_counter()
        self.case_name = str(config.get("case", {}).get("name", "")) if isinstance(config.get("case"), dict) \
            else str(config.get("case", ""))
        self.seed = int(config.get("seed", 0) or 0)
        payload = {"record_format": RECORD_FORMAT, "record_version": RECORD_VERSION}
        payload.update(config)
        old = self.resumed
        if old is not None:
            payload["resumed"] = {"from_generation": int(old.state.generation),
                                  "interrupted_file": self.interrupted_path.name if self.interrupted_path else None}
            ns = old.config_log_time or self.t_open
        else:
            ns = self.t_open
        msg = {"header": {"stamp": _stamp(ns), "frame_id": ""}, "json": _dumps(payload)}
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

    def generation(self, gen: int, info: dict) -> None:
        t0 = time.perf_counter()
        self._flush_small()
        state = info["state"]
        ns = self.writer.now()
        pattern = np.asarray(info.get("elite_pattern"), dtype=float)
        if pattern.ndim == 1:
            pattern = pattern[:, None]
        P, D = np.shape(state.positions)
        arrays = [np.asarray(getattr(state, k), dtype=np.float64) for k in _STATE_ARRAYS]
        dims = []
        for k, a in zip(_STATE_ARRAYS, arrays):
            rows = a.shape[0] if a.ndim else 1
            dims.append({"label": k, "size": int(rows), "stride": int(a.size)})
        dims.append({"label": "gbest_f", "size": 1, "stride": 1})
        data = np.concatenate([a.ravel() for a in arrays] + [np.array([float(state.gbest_f)])])
        extra = {"generation": int(state.generation), "particles": int(P), "dimension": int(D),
                 "rng_state": state.rng_state}
        msg = {
            "header": {"stamp": _stamp(ns), "frame_id": ""},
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
            "info_json": _dumps(extra),
        }
        self.writer.write("/optimizer_progress", msg, ns)
        # the swarm state after the progress of the same generation: a generation is
        # complete (resumable) once its state message is in the file
        self.writer.write("/optimizer_state", {"layout": {"dim": dims, "data_offset": 0}, "data": data}, self.writer.now())
        self.writer.flush()
        self.wall_overhead_s += time.perf_counter() - t0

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
            from .conversions import network_description

            class _M:  # attribute holder for conversions.network_description
                pass

            m = _M()
            m.header = _M()
            m.header.stamp = _M()
            ns = self.writer.now()
            network_description(best.network, "optimized", stamp=ns / 1e9, msg=m)
            d = {k: getattr(m, k) for k in vars(m) if k != "header"}
            d["header"] = {"stamp": _stamp(ns), "frame_id": ""}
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
        self.writer.write("/run_result", {"header": {"stamp": _stamp(ns), "frame_id": ""}, "success": True,
                                          "error": "", "run_dir": str(report.get("run_dir") or ""),
                                          "json": _dumps(report)}, ns)
        self.writer.flush()
        self.wall_overhead_s += time.perf_counter() - t0

    def abandon(self) -> None:
        """Undo a resume that failed before any new generation: the new file goes, and the
        record that was ``run.mcap`` before this attempt is put back in its place."""
        self.writer.close()
        if self.interrupted_path is not None and self.interrupted_path.exists():
            os.replace(self.interrupted_path, self.path)
            self.interrupted_path = None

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


# ============================================================================ reader
@dataclass
class RunRecord:
    """What :func:`read_run` found in a record. Arrays are numpy; JSON payloads dicts."""

    path: str
    config: dict | None = None
    record_version: int | None = None
    result: dict | None = None
    network: dict | None = None
    progress: list = field(default_factory=list)  # dicts, in generation order
    states: dict = field(default_factory=dict)  # generation -> dict of arrays (+ rng_state)
    batches: list = field(default_factory=list)  # dicts: inputs, outputs, ok, plant, log_time
    validation: dict | None = None  # grid, truth, prediction
    time_history: dict | None = None  # t_s, columns -> arrays
    topics: dict = field(default_factory=dict)  # topic -> {"type", "count"}
    log_times: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    complete: bool = False  # the file has its footer (closed properly)
    raw: list = field(default_factory=list)  # (topic, type, log_time, data) if keep_raw
    config_log_time: int | None = None

    @property
    def generations(self) -> np.ndarray:
        return np.array([p["generation"] for p in self.progress], dtype=int)

    @property
    def elite_mse(self) -> np.ndarray:
        return np.array([p["elite_mse"] for p in self.progress], dtype=float)

    @property
    def mean_mse(self) -> np.ndarray:
        return np.array([p["mean_mse"] for p in self.progress], dtype=float)

    @property
    def last_generation(self) -> int:
        return int(self.progress[-1]["generation"]) if self.progress else 0

    def summary(self) -> dict:
        cfg = self.config or {}
        return {
            "path": self.path,
            "complete": self.complete,
            "record_version": self.record_version,
            "topics": self.topics,
            "messages": int(sum(t["count"] for t in self.topics.values())),
            "case": (cfg.get("case") or {}).get("name") if isinstance(cfg.get("case"), dict) else cfg.get("case"),
            "seed": cfg.get("seed"),
            "generations_recorded": self.last_generation,
            "generations_planned": cfg.get("generations"),
            "warnings": list(self.warnings),
        }


def _warn(rec: RunRecord, text: str) -> None:
    rec.warnings.append(text)
    warnings.warn(f"{rec.path}: {text}", RecordWarning, stacklevel=3)


_MAGIC = b"\x89MCAP0\r\n"


def read_run(path, *, keep_raw: bool = False) -> RunRecord:
    """Read a run record, tolerantly.

    A file cut short (a killed run) gives every message up to the last complete chunk,
    with a :class:`RecordWarning` naming the problem. An empty file, a file that is not
    MCAP, an MCAP file with none of the suite's messages, or a record newer than this
    suite reads raise :class:`RecordError`. A channel whose schema cannot be decoded is
    warned about and its messages skipped. The file is opened read-only.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    rec = RunRecord(path=str(path))
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise RecordError(f"cannot read run record {path}: {exc.strerror or exc}") from None
    if path.is_dir():
        raise RecordError(f"{path} is a folder, not a run record (did you mean {path / 'run.mcap'}?)")
    if size == 0:
        raise RecordError(f"run record {path} is empty (0 bytes)")
    with open(path, "rb") as fh:
        head = fh.read(len(_MAGIC))
        if head != _MAGIC[: len(head)] or len(head) < len(_MAGIC):
            if head == _MAGIC[: len(head)]:
                raise RecordError(f"run record {path} is cut short inside the MCAP header ({size} bytes)")
            raise RecordError(f"{path} is not an MCAP file (no MCAP magic bytes); not a run record")
        fh.seek(0)
        factory = DecoderFactory()
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        decoders: dict[int, Any] = {}
        bad_channels: set[int] = set()
        ctx = {"cfg_checked": False}
        try:
            for r in StreamReader(fh, skip_magic=False).records:
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    channels[r.id] = r
                    sch = schemas.get(r.schema_id)
                    tname = sch.name if sch is not None else "?"
                    topic = _ALIASES.get(r.topic, r.topic)
                    rec.topics.setdefault(topic, {"type": tname, "count": 0})
                    try:
                        dec = factory.decoder_for(r.message_encoding, sch)
                    except Exception as exc:  # noqa: BLE001 - a schema mcap_ros2 cannot parse
                        dec = None
                        _warn(rec, f"channel {r.topic!r}: schema {tname!r} cannot be parsed ({exc}); "
                                   f"its messages are skipped")
                        bad_channels.add(r.id)
                    if dec is None and r.id not in bad_channels:
                        enc = sch.encoding if sch is not None else "none"
                        _warn(rec, f"channel {r.topic!r}: unknown schema {tname!r} (encoding {enc!r}, message "
                                   f"encoding {r.message_encoding!r}); its messages are skipped")
                        bad_channels.add(r.id)
                    decoders[r.id] = dec
                elif isinstance(r, Message):
                    ch = channels.get(r.channel_id)
                    if ch is None:
                        _warn(rec, f"message on unknown channel id {r.channel_id} skipped")
                        continue
                    topic = _ALIASES.get(ch.topic, ch.topic)
                    rec.topics[topic]["count"] += 1
                    rec.log_times.append(int(r.log_time))
                    dec = decoders.get(r.channel_id)
                    if dec is None:
                        continue
                    try:
                        msg = dec(r.data)
                    except Exception as exc:  # noqa: BLE001
                        _warn(rec, f"message on {ch.topic!r} at log time {r.log_time} cannot be decoded ({exc}); "
                                   f"skipped")
                        continue
                    tname = schemas[ch.schema_id].name
                    _dispatch(rec, topic, tname, msg, r.log_time, ctx)
                    if keep_raw:
                        rec.raw.append((ch.topic, tname, int(r.log_time), bytes(r.data)))
                elif isinstance(r, Footer):
                    rec.complete = True
        except RecordError:
            raise
        except (McapError, EOFError, struct.error, ValueError, KeyError, IndexError, OSError) as exc:
            why = type(exc).__name__ + (f": {exc}" if str(exc) else "")
            _warn(rec, f"record cut short or damaged after {len(rec.log_times)} messages ({why}); "
                       f"using every message before that point")
        except Exception as exc:  # noqa: BLE001 - e.g. zstd errors on a cut chunk
            _warn(rec, f"record cut short or damaged after {len(rec.log_times)} messages "
                       f"({type(exc).__name__}: {exc}); using every message before that point")
    if not rec.complete and not any("cut short" in w for w in rec.warnings):
        _warn(rec, "record has no MCAP footer (the run was interrupted or is still being written); "
                   "using every complete chunk")
    suite = {"tilt_interfaces/msg/RunConfig", "tilt_interfaces/msg/ModelBatch",
             "tilt_interfaces/msg/OptimizerProgress", "tilt_interfaces/msg/RunResult",
             "tilt_interfaces/msg/NetworkDescription"}
    if not any(t["type"] in suite for t in rec.topics.values()):
        if not rec.topics:
            raise RecordError(f"{path} is an MCAP file without any channel readable before the "
                              f"{'cut' if not rec.complete else 'end'}; not a run record")
        raise RecordError(f"{path} is an MCAP file but not a run record (no tilt_interfaces messages; topics: "
                          f"{', '.join(sorted(rec.topics))})")
    if rec.config is None:
        _warn(rec, "no readable /run_config message (a recording of the ROS topics without the run's "
                   "configuration?)")
    rec.progress.sort(key=lambda p: p["generation"])
    return rec


def _arr(v) -> np.ndarray:
    return np.asarray(v, dtype=np.float64)


def _dispatch(rec: RunRecord, topic: str, tname: str, msg, log_time: int, ctx: dict) -> None:
    base = tname.rsplit("/", 1)[-1]
    if base == "RunConfig" and topic == "/run_config":
        try:
            cfg = json.loads(msg.json)
        except json.JSONDecodeError as exc:
            _warn(rec, f"/run_config JSON unreadable ({exc}); configuration skipped")
            return
        fmt, ver = cfg.pop("record_format", None), cfg.pop("record_version", None)
        if fmt not in (None, RECORD_FORMAT):
            raise RecordError(f"{rec.path}: /run_config is record format {fmt!r}, not {RECORD_FORMAT!r}")
        if isinstance(ver, int) and ver > RECORD_VERSION:
            raise RecordError(f"{rec.path} is run-record version {ver}, newer than this suite reads "
                              f"(up to {RECORD_VERSION}); upgrade tilt_msgs_py")
        if rec.config is None:
            rec.config, rec.record_version = cfg, ver
            rec.config_log_time = int(log_time)
        return
    if base == "RunResult":
        try:
            rec.result = json.loads(msg.json) if msg.json else {"success": bool(msg.success), "error": msg.error}
        except json.JSONDecodeError as exc:
            _warn(rec, f"/run_result JSON unreadable ({exc}); result skipped")
        return
    if base == "OptimizerProgress":
        info = {}
        if msg.info_json:
            try:
                info = json.loads(msg.info_json)
            except json.JSONDecodeError:
                info = {}
        pat = _arr(msg.elite_pattern)
        rows, cols = int(msg.rows), int(msg.cols)
        rec.progress.append({
            "generation": int(msg.generation), "elite_mse": float(msg.elite_fitness),
            "mean_mse": float(msg.mean_fitness), "evaluations": int(msg.evaluations),
            "wall_s": float(msg.wall_time),
            "elite_pattern": pat.reshape(rows, cols) if rows * cols == pat.size and rows else pat,
            "info": info, "log_time": int(log_time),
        })
        return
    if base == "Float64MultiArray" and topic == "/optimizer_state":
        data = _arr(msg.data)
        out, off = {}, int(msg.layout.data_offset)
        for dim in msg.layout.dim:
            n = int(dim.stride)
            seg = data[off: off + n]
            off += n
            out[dim.label] = seg.reshape(int(dim.size), -1) if int(dim.size) and n % int(dim.size) == 0 else seg
        if "positions" not in out or not rec.progress:
            return
        last = rec.progress[-1]
        if "rng_state" not in last["info"]:
            return
        out.update(rng_state=last["info"]["rng_state"], complete=True, log_time=int(log_time))
        rec.states[int(last["generation"])] = out
        return
    if base == "Float64MultiArray" and topic == "/time_history":
        data = _arr(msg.data)
        dims = list(msg.layout.dim)
        if len(dims) == 2:
            T, C = int(dims[0].size), int(dims[1].size)
            M = data.reshape(T, C)
            names = dims[1].label.split(",")
            rec.time_history = {"t_s": M[:, 0], "columns": names[1:], "data": M[:, 1:], "matrix": M}
        return
    if base == "ModelBatch":
        X = _arr(msg.inputs).reshape(int(msg.rows), int(msg.cols))
        k = int(msg.output_cols)
        Y = _arr(msg.outputs).reshape(int(msg.rows), k) if k else np.zeros((int(msg.rows), 0))
        b = {"plant": str(msg.plant), "input_names": list(msg.input_names), "output_names": list(msg.output_names),
             "inputs": X, "outputs": Y, "ok": np.asarray(list(msg.ok), dtype=bool), "log_time": int(log_time),
             "eval_time": float(msg.eval_time)}
        if topic == "/validation_grid":
            rec.validation = dict(rec.validation or {}, grid=X, truth=Y, input_names=b["input_names"],
                                  output_names=b["output_names"])
        elif topic == "/validation_prediction":
            rec.validation = dict(rec.validation or {}, prediction=Y, prediction_grid=X)
        else:
            rec.batches.append(b)
        return
    if base == "NetworkDescription":
        try:
            rec.network = json.loads(msg.network_json) if msg.network_json else None
        except json.JSONDecodeError as exc:
            _warn(rec, f"/network JSON unreadable ({exc}); network skipped")
        return


# ============================================================================ resume
@dataclass
class Resumed:
    """What a killed run's record gives for ``--resume`` (see :func:`load_resume`)."""

    config: dict
    state: Any  # tilt_optimizer.dpsork.SwarmState
    elite_mse: np.ndarray
    mean_mse: np.ndarray
    path: Path
    config_log_time: int | None
    raw_messages: list  # (topic, type, log_time, data) up to the last complete generation
    record: RunRecord | None = None


def _resumable(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordWarning)
        rec = read_run(path, keep_raw=True)
    if rec.config is None:
        raise RecordError(f"cannot resume from {path}: it has no readable /run_config")
    done = [g for g, s in rec.states.items() if s.get("complete")]
    if not done:
        raise RecordError(f"cannot resume from {path}: no complete generation recorded (state and progress); "
                          f"start the run again")
    return rec, done


def load_resume(run_dir) -> Resumed:
    """Read ``RUN_DIR/run.mcap`` of a killed run for ``tiltrotor optimize --resume``.

    ``state`` is the swarm after the last generation whose state and progress are both in
    the record; ``elite_mse``/``mean_mse`` are generations 1..state.generation.
    """
    from tilt_optimizer.dpsork import SwarmState

    run_dir = Path(run_dir)
    path = run_dir / "run.mcap" if run_dir.is_dir() else run_dir
    if not path.exists():
        raise RecordError(f"cannot resume: {path} does not exist (was the run recorded?)")
    # A resume that was itself killed before its first generation leaves a stub run.mcap
    # beside the record it came from (run.interrupted*.mcap): fall back to the newest of
    # those that holds a complete generation, so no recorded progress is ever out of reach.
    candidates = [path] + sorted(path.parent.glob(path.stem + ".interrupted*.mcap"),
                                 key=lambda p: p.stat().st_mtime, reverse=True)
    first_error = None
    for cand in candidates:
        try:
            rec, done = _resumable(cand)
        except RecordError as exc:
            first_error = first_error or exc
            continue
        path = cand
        break
    else:
        raise first_error
    g = max(done)
    s = rec.states[g]
    prog = [p for p in rec.progress if p["generation"] <= g]
    if [p["generation"] for p in prog] != list(range(1, g + 1)):
        raise RecordError(f"cannot resume from {path}: generations 1..{g} are not all recorded")
    state = SwarmState(
        generation=g,
        positions=s["positions"].copy(),
        velocities=s["velocities"].copy(),
        fitness=s["fitness"].ravel().copy(),
        pbest_x=s["pbest_x"].copy(),
        pbest_f=s["pbest_f"].ravel().copy(),
        gbest_x=s["gbest_x"].ravel().copy(),
        gbest_f=float(s["gbest_f"].ravel()[0]),
        rng_state=s["rng_state"],
    )
    cut = s["log_time"]
    raw = [m for m in rec.raw if m[2] <= cut and _ALIASES.get(m[0], m[0]) != "/run_config"]
    return Resumed(
        config=rec.config,
        state=state,
        elite_mse=np.array([p["elite_mse"] for p in prog], dtype=float),
        mean_mse=np.array([p["mean_mse"] for p in prog], dtype=float),
        path=path,
        config_log_time=rec.config_log_time,
        raw_messages=raw,
        record=rec,
    )

