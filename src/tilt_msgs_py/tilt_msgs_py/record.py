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

This module is the generic part: :class:`RecordWriter` (messages encoded to CDR by
:mod:`tilt_msgs_py.cdr`, written with :class:`mcap.writer.Writer`) and :func:`read_run`
(decoded by ``mcap_ros2.decoder.DecoderFactory`` from :class:`mcap.stream_reader.StreamReader`
records, every chunk's CRC checked, a file cut short read up to its last complete chunk).
What a run writes and how it resumes lives with the run: ``tilt_optimizer.run.recorder``
and ``tilt_optimizer.run.resume``.

Every record starts with a ``rosbag2`` metadata record holding ``ROS_DISTRO`` (what
rosbag2's MCAP storage plugin writes, so ``ros2 bag info`` shows the distro): the
``ROS_DISTRO`` environment variable, else ``jazzy`` (the distro the suite is built for).
"""
from __future__ import annotations

import json
import os
import struct
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .cdr import CdrEncoder
from .definitions import msgdef

__all__ = [
    "RECORD_FORMAT",
    "RECORD_VERSION",
    "TOPICS",
    "RecordError",
    "RecordHoldsNothing",
    "RecordWarning",
    "RecordWriter",
    "RunRecord",
    "read_run",
    "msg_to_dict",
    "ALIASES",
    "ros_distro",
    "stamp_dict",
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
ALIASES = {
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


class RecordHoldsNothing(RecordError):
    """A run record with nothing readable in it yet: empty, cut inside its MCAP header, or
    cut before its first channel (a run stopped in its first second)."""


class RecordWarning(UserWarning):
    """A run record read with problems (cut short, unknown schema): what is readable is used."""


def ros_distro() -> str:
    """The ROS distro a record names: ``$ROS_DISTRO`` if set (and not empty), else ``jazzy``."""
    return os.environ.get("ROS_DISTRO") or "jazzy"


def msg_to_dict(msg) -> Any:
    """A generated rclpy message (or anything with ``get_fields_and_field_types``) as dicts."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {k: msg_to_dict(getattr(msg, k)) for k in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)):
        return [msg_to_dict(v) for v in msg]
    return msg


# ============================================================================ writer
def stamp_dict(ns: int) -> dict:
    """A ``builtin_interfaces/Time`` as a dict, from nanoseconds since the epoch."""
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


class RecordWriter:
    """MCAP writer of the suite's topics (ROS 2 profile, ros2msg schemas, zstd chunks).

    ``write(topic, msg, log_time=None)``: ``msg`` is a dict (or object) with the type's
    fields; log times are made strictly increasing. Used by ``tilt_optimizer.run.recorder.RunRecorder`` and by
    the ROS recorder node, so both paths write the same file.
    """

    def __init__(self, path, *, chunk_size: int = 4 * 1024 * 1024, types: dict[str, str] | None = None):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self._fh = open(self.path, "wb")
        self._w = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._w.start(profile="ros2", library=f"tilt_msgs_py.record/{RECORD_VERSION}")
        # what rosbag2's MCAP storage writes, so `ros2 bag info` names the distro
        self._w.add_metadata("rosbag2", {"ROS_DISTRO": ros_distro()})
        self._types = dict(TOPICS, **(types or {}))
        self._schemas: dict[str, int] = {}
        self._encoders: dict[str, CdrEncoder] = {}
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
            text = msgdef(tname)
            self._schemas[tname] = self._w.register_schema(name=tname, encoding="ros2msg", data=text.encode())
            self._encoders[tname] = CdrEncoder(tname)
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
    complete: bool = False  # the file has its footer (closed properly) and no damaged chunk
    damaged: str | None = None  # what is damaged (a chunk whose CRC does not match), if anything
    replaced_config: bool = False  # several /run_config came before the first generation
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
            "damaged": self.damaged,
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


def _check_summary_crc(rec: RunRecord, path: Path, size: int, footer) -> None:
    """The footer's CRC of the summary section (the indexes and statistics other MCAP
    tools seek with): a mismatch marks the record damaged there, though every message was
    read from the data section. A CRC of 0 means none was written (MCAP spec)."""
    import zlib

    start, crc = int(footer.summary_start), int(footer.summary_crc)
    if crc == 0 or start <= 0 or start >= size - 12:
        return
    with open(path, "rb") as fh:  # the CRC runs from the summary's start up to the footer's CRC field
        fh.seek(start)
        got = zlib.crc32(fh.read(size - 12 - start))
    if got != crc:
        rec.damaged = (f"the summary section (its CRC {got:#010x} is not the footer's {crc:#010x}; every "
                       f"message was read from the intact data section, but MCAP tools that seek with the "
                       f"summary's indexes may misread the file)")
        _warn(rec, f"record damaged in {rec.damaged}")


def read_run(path, *, keep_raw: bool = False) -> RunRecord:
    """Read a run record, tolerantly.

    A file cut short (a killed run) gives every message up to the last complete chunk,
    with a :class:`RecordWarning` naming the problem. An empty file, a file that is not
    MCAP, an MCAP file with none of the suite's messages, or a record newer than this
    suite reads raise :class:`RecordError`. A channel whose schema cannot be decoded is
    warned about and its messages skipped. The file is opened read-only.
    """
    from mcap.exceptions import EndOfFile
    from mcap.records import Channel, Chunk, Footer, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk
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
        raise RecordHoldsNothing(f"run record {path} is empty (0 bytes)")
    with open(path, "rb") as fh:
        head = fh.read(len(_MAGIC))
        if head != _MAGIC[: len(head)] or len(head) < len(_MAGIC):
            if head == _MAGIC[: len(head)]:
                raise RecordHoldsNothing(f"run record {path} is cut short inside the MCAP header ({size} bytes)")
            raise RecordError(f"{path} is not an MCAP file (no MCAP magic bytes); not a run record")
        fh.seek(0)
        factory = DecoderFactory()
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        decoders: dict[int, Any] = {}
        bad_channels: set[int] = set()
        reader = StreamReader(fh, skip_magic=False, emit_chunks=True, validate_crcs=True)
        n_chunk = 0

        def records():  # every record, chunks opened and their CRCs checked one by one
            nonlocal n_chunk
            for r in reader.records:
                if isinstance(r, Chunk):
                    n_chunk += 1
                    yield from breakup_chunk(r, validate_crc=True)
                else:
                    yield r

        try:
            for r in records():
                if isinstance(r, Schema):
                    schemas[r.id] = r
                elif isinstance(r, Channel):
                    _channel(rec, r, schemas, channels, decoders, bad_channels, factory)
                elif isinstance(r, Message):
                    _message(rec, r, schemas, channels, decoders, keep_raw)
                elif isinstance(r, Footer):
                    rec.complete = rec.damaged is None
                    _check_summary_crc(rec, path, size, r)
        except RecordError:
            raise
        except (EndOfFile, EOFError, struct.error) as exc:  # the file ends inside a record: cut short
            why = type(exc).__name__ + (f": {exc}" if str(exc) else "")
            _warn(rec, f"record cut short after {len(rec.log_times)} messages ({why}); "
                       f"using every message before that point")
        except Exception as exc:  # noqa: BLE001 - a CRC mismatch, a zstd error, a bad length
            rec.complete = False
            where = f"chunk {n_chunk}" if n_chunk else "the data before the first chunk"
            rec.damaged = f"{where} (after {len(rec.log_times)} messages): {type(exc).__name__}: {exc}"
            _warn(rec, f"record damaged in {rec.damaged}; only the messages before it are used and the "
                       f"record cannot be resumed from")
    if not rec.complete and rec.damaged is None and not any("cut short" in w for w in rec.warnings):
        _warn(rec, "record has no MCAP footer (the run was interrupted or is still being written); "
                   "using every complete chunk")
    suite = {"tilt_interfaces/msg/RunConfig", "tilt_interfaces/msg/ModelBatch",
             "tilt_interfaces/msg/OptimizerProgress", "tilt_interfaces/msg/RunResult",
             "tilt_interfaces/msg/NetworkDescription"}
    if not any(t["type"] in suite for t in rec.topics.values()):
        if not rec.topics and rec.damaged:
            raise RecordError(f"{path} is damaged in {rec.damaged}, before any channel could be read")
        if not rec.topics:
            kind = RecordHoldsNothing if not rec.complete else RecordError  # cut before its first channel
            raise kind(f"{path} is an MCAP file without any channel readable before the "
                       f"{'cut' if not rec.complete else 'end'}; not a run record")
        raise RecordError(f"{path} is an MCAP file but not a run record (no tilt_interfaces messages; topics: "
                          f"{', '.join(sorted(rec.topics))})")
    if rec.config is None:
        _warn(rec, "no readable /run_config message (a recording of the ROS topics without the run's "
                   "configuration?)")
    rec.progress.sort(key=lambda p: p["generation"])
    gens = rec.config.get("generations") if isinstance(rec.config, dict) else None
    if isinstance(gens, int) and rec.progress and not 1 <= rec.progress[0]["generation"] <= \
            rec.progress[-1]["generation"] <= gens:
        outside = next(p["generation"] for p in (rec.progress[0], rec.progress[-1])
                       if not 1 <= p["generation"] <= gens)
        rec.damaged = rec.damaged or (f"/optimizer_progress: generation {outside} is outside the run's "
                                      f"1..{gens} of its /run_config")
        _warn(rec, f"record damaged in {rec.damaged}")
    _drop_other_runs_result(rec)
    return rec


def _drop_other_runs_result(rec: RunRecord) -> None:
    """A /run_result whose case or seed is not the configuration's is another run's (a
    latched one, delivered to a late recorder in another order than its configuration):
    dropped with a warning, so a run cut short is not reported finished."""
    if not isinstance(rec.result, dict) or not isinstance(rec.config, dict):
        return
    case = rec.config.get("case")
    case = case.get("name") if isinstance(case, dict) else case
    got = (rec.result.get("case"), rec.result.get("seed"))
    if None in got or case is None or "seed" not in rec.config:
        return
    if got != (case, rec.config.get("seed")):
        _warn(rec, f"the /run_result is of another run (case {got[0]}, seed {got[1]}; the configuration is "
                   f"case {case}, seed {rec.config.get('seed')}): skipped")
        rec.result = None


def _channel(rec, r, schemas, channels, decoders, bad_channels, factory) -> None:
    channels[r.id] = r
    sch = schemas.get(r.schema_id)
    tname = sch.name if sch is not None else "?"
    topic = ALIASES.get(r.topic, r.topic)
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


def _message(rec, r, schemas, channels, decoders, keep_raw) -> None:
    ch = channels.get(r.channel_id)
    if ch is None:
        _warn(rec, f"message on unknown channel id {r.channel_id} skipped")
        return
    topic = ALIASES.get(ch.topic, ch.topic)
    rec.topics[topic]["count"] += 1
    rec.log_times.append(int(r.log_time))
    dec = decoders.get(r.channel_id)
    if dec is None:
        return
    try:
        msg = dec(r.data)
    except Exception as exc:  # noqa: BLE001
        _warn(rec, f"message on {ch.topic!r} at log time {r.log_time} cannot be decoded ({exc}); skipped")
        return
    tname = schemas[ch.schema_id].name
    _dispatch(rec, topic, tname, msg, r.log_time)
    if keep_raw:
        rec.raw.append((ch.topic, tname, int(r.log_time), bytes(r.data)))


def _arr(v) -> np.ndarray:
    return np.asarray(v, dtype=np.float64)


def _object(rec: RunRecord, topic: str, field_name: str, value):
    """``value`` (a decoded JSON payload), refused unless it is a JSON object."""
    if not isinstance(value, dict):
        raise RecordError(f"{rec.path}: the {field_name} field of {topic} holds a JSON {_json_kind(value)}, "
                          f"not a JSON object; the record is damaged or was not written by this suite")
    return value


def _json_kind(value) -> str:
    return {list: "array", str: "string", bool: "boolean", int: "number", float: "number",
            type(None): "null"}.get(type(value), type(value).__name__)


def _sized(rec: RunRecord, topic: str, field_name: str, got: int, want: int, layout: str) -> None:
    if got != want:
        raise RecordError(f"{rec.path}: the {field_name} field of {topic} holds {got} numbers where its "
                          f"{layout} needs {want}; the record is damaged or was not written by this suite")


def _dispatch(rec: RunRecord, topic: str, tname: str, msg, log_time: int) -> None:
    base = tname.rsplit("/", 1)[-1]
    if base == "RunConfig" and topic == "/run_config":
        try:
            cfg = json.loads(msg.json)
        except json.JSONDecodeError as exc:
            _warn(rec, f"/run_config JSON unreadable ({exc}); configuration skipped")
            return
        _object(rec, "/run_config", "json", cfg)
        fmt, ver = cfg.pop("record_format", None), cfg.pop("record_version", None)
        if fmt not in (None, RECORD_FORMAT):
            raise RecordError(f"{rec.path}: /run_config is record format {fmt!r}, not {RECORD_FORMAT!r}")
        if isinstance(ver, int) and ver > RECORD_VERSION:
            raise RecordError(f"{rec.path} is run-record version {ver}, newer than this suite reads "
                              f"(up to {RECORD_VERSION}); upgrade tilt_msgs_py")
        # the run's configuration is the last one before its first generation: a recorder
        # started after an earlier run first receives that run's latched (transient-local)
        # /run_config, then the recorded run's
        if rec.config is None or not rec.progress:
            if rec.config is not None:
                rec.result = None  # a result before the run's configuration is an earlier run's
                if not rec.replaced_config:
                    rec.replaced_config = True
                    _warn(rec, "several /run_config messages before the first generation (a recording "
                               "started after an earlier run gets its latched configuration first); the last "
                               "one is used")
            rec.config, rec.record_version = cfg, ver
            rec.config_log_time = int(log_time)
        return
    if base == "RunResult":
        try:
            result = json.loads(msg.json) if msg.json else {"success": bool(msg.success), "error": msg.error}
        except json.JSONDecodeError as exc:
            _warn(rec, f"/run_result JSON unreadable ({exc}); result skipped")
            return
        rec.result = _object(rec, topic, "json", result)
        return
    if base == "OptimizerProgress":
        info = {}
        if msg.info_json:
            try:
                info = json.loads(msg.info_json)
            except json.JSONDecodeError:
                info = {}
            _object(rec, f"{topic} (generation {int(msg.generation)})", "info_json", info)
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
            _sized(rec, topic, "data", data.size, T * C, f"layout {T} x {C}")
            M = data.reshape(T, C)
            names = dims[1].label.split(",")
            rec.time_history = {"t_s": M[:, 0], "columns": names[1:], "data": M[:, 1:], "matrix": M}
        return
    if base == "ModelBatch":
        rows, cols, k = int(msg.rows), int(msg.cols), int(msg.output_cols)
        X, Y = _arr(msg.inputs), _arr(msg.outputs)
        _sized(rec, topic, "inputs", X.size, rows * cols, f"rows {rows} x cols {cols}")
        _sized(rec, topic, "outputs", Y.size, rows * k, f"rows {rows} x output_cols {k}")
        _sized(rec, topic, "ok", len(msg.ok), rows, f"rows {rows}")
        X = X.reshape(rows, cols)
        Y = Y.reshape(rows, k) if k else np.zeros((rows, 0))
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
            net = json.loads(msg.network_json) if msg.network_json else None
        except json.JSONDecodeError as exc:
            _warn(rec, f"/network JSON unreadable ({exc}); network skipped")
            return
        rec.network = None if net is None else _object(rec, topic, "network_json", net)
        return


