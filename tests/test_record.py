"""The MCAP run record (tilt_msgs_py.record): what a run writes, read by a separate reader
(the plain mcap + mcap_ros2 libraries), and the tolerant reader on bad input."""
import hashlib
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tilt_msgs_py import record as R
from runs import run as run_case
from tilt_optimizer.run.recorder import RunRecorder

mcap_reader = pytest.importorskip("mcap.reader")
mcap_ros2_decoder = pytest.importorskip("mcap_ros2.decoder")


@pytest.fixture(scope="module")
def peaks_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("peaks") / "run"
    report = run_case("peaks20", seed=1, generations=8, particles=8, random_draws=5, figures=False, out_dir=out)
    return out / "run.mcap", report


@pytest.fixture(scope="module")
def vdp_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("vdp") / "run"
    report = run_case("vanderpol", seed=2, generations=4, particles=6, random_draws=3, figures=False, out_dir=out)
    return out / "run.mcap", report


def _sha(p):
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def _plain_read(path):
    """Every message through the libraries alone (no suite code)."""
    with open(path, "rb") as fh:
        reader = mcap_reader.make_reader(fh, decoder_factories=[mcap_ros2_decoder.DecoderFactory()])
        summary = reader.get_summary()
        msgs = [(s, c, m, d) for s, c, m, d in reader.iter_decoded_messages(log_time_order=False)]
    return summary, msgs


@pytest.mark.parametrize("which", ["peaks_run", "vdp_run"])
def test_separate_reader_decodes_every_message_with_schemas(which, request):
    path, report = request.getfixturevalue(which)
    summary, msgs = _plain_read(path)
    assert summary.statistics.message_count == len(msgs) > 0
    # a ros2msg schema for every channel, with the type the record documents
    assert set(summary.channels) == {c.id for _, c, _, _ in msgs}
    for ch in summary.channels.values():
        sch = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "cdr"
        assert sch.encoding == "ros2msg" and sch.data
        assert sch.name == R.TOPICS[ch.topic], ch.topic
    topics = [c.topic for _, c, _, _ in msgs]
    assert topics[0] == "/run_config" and topics[-1] == "/run_result"
    cfg = json.loads(msgs[0][3].json)
    assert cfg["record_format"] == "tilt-run-record" and cfg["record_version"] == 1
    assert cfg["seed"] == report["seed"] and cfg["case"]["name"] == report["case"]
    assert "software" in cfg
    # log times strictly increasing in file order
    times = [m.log_time for _, _, m, _ in msgs]
    assert all(a < b for a, b in zip(times, times[1:]))
    gens = [d.generation for _, c, _, d in msgs if c.topic == "/optimizer_progress"]
    assert gens == list(range(1, report["generations"] + 1))
    elite = [d.elite_fitness for _, c, _, d in msgs if c.topic == "/optimizer_progress"]
    assert elite == report["optimized"]["elite_mse"]
    res = json.loads([d for _, c, _, d in msgs if c.topic == "/run_result"][0].json)
    assert res["optimized"]["mse"] == report["optimized"]["mse"]
    assert "baselines" in res
    net = [d for _, c, _, d in msgs if c.topic == "/network"][0]
    assert net.n_neurons == report["network"]["n_neurons"] and json.loads(net.network_json)["format"]
    if which == "vdp_run":
        assert "/time_history" in topics


def test_encoding_is_byte_identical_to_mcap_ros2_writer(vdp_run):
    """The record's fast CDR encoder gives exactly what mcap_ros2's own writer gives."""
    from mcap_ros2.writer import Writer

    path, _ = vdp_run
    _, msgs = _plain_read(path)

    def todict(o):
        if hasattr(o, "__slots__"):
            return {k: todict(getattr(o, k)) for k in o.__slots__}
        if isinstance(o, list):
            return [todict(v) for v in o]
        return o

    buf = io.BytesIO()
    w = Writer(buf)
    schemas = {}
    for s, c, m, d in msgs:
        if s.id not in schemas:
            schemas[s.id] = w.register_msgdef(s.name, s.data.decode())
        w.write_message(c.topic, schemas[s.id], todict(d), log_time=m.log_time)
    w.finish()
    buf.seek(0)
    theirs = [m.data for _, _, m in mcap_reader.make_reader(buf).iter_messages(log_time_order=False)]
    assert theirs == [m.data for _, _, m, _ in msgs]


def test_suite_reader_round_trip(peaks_run):
    path, report = peaks_run
    rec = R.read_run(path)
    assert rec.complete and not rec.warnings
    assert rec.config["seed"] == 1 and rec.record_version == 1
    np.testing.assert_array_equal(rec.elite_mse, report["optimized"]["elite_mse"])
    assert rec.result["optimized"]["mse"] == report["optimized"]["mse"]
    v = rec.validation
    assert v["grid"].shape == (41 * 41, 2) and v["truth"].shape == (41 * 41, 1)
    assert v["prediction"].shape == v["truth"].shape
    # the grid, test set, every generation and every baseline query
    assert len(rec.batches) >= 2 + report["generations"]
    # (report["plant_points"] counts up to the optimized score; the baselines query more)
    assert sum(b["inputs"].shape[0] for b in rec.batches) > report["plant_points"]
    assert set(rec.states) == set(range(1, report["generations"] + 1))


def test_state_round_trips_bit_exactly(tmp_path):
    from tilt_optimizer.core.dpsork import SwarmState

    rng = np.random.default_rng(5)
    st = SwarmState(3, rng.random((4, 6)), rng.normal(size=(4, 6)), np.array([1.0, np.inf, 0.1 + 0.2, 3e-300]),
                    rng.random((4, 6)), rng.random(4), rng.random(6), 0.1 + 0.2, rng.bit_generator.state)
    rec = RunRecorder(tmp_path / "run.mcap")
    rec.config({"case": {"name": "x"}, "seed": 0})
    for g in (1, 2, 3):
        rec.generation(g, {"elite_mse": 0.5, "mean_mse": 1.0, "evaluations": 4 * g, "wall_s": 0.1,
                           "elite_pattern": np.zeros((3, 2)), "state": st})
    rec.close()
    back = R.read_run(tmp_path / "run.mcap").states[3]
    for k in ("positions", "velocities", "pbest_x"):
        assert back[k].tobytes() == getattr(st, k).tobytes()
    for k in ("fitness", "pbest_f", "gbest_x"):
        assert back[k].ravel().tobytes() == np.asarray(getattr(st, k)).tobytes()
    assert float(back["gbest_f"].ravel()[0]) == st.gbest_f
    assert back["rng_state"] == st.rng_state


def test_wrapped_plant_delegates_and_records(tmp_path):
    from tilt_optimizer.experiments.cases import get_case

    plant = get_case("peaks20").plant()
    rec = RunRecorder(tmp_path / "run.mcap")
    wp = rec.wrap_plant(plant)
    assert (wp.name, wp.inputs, wp.outputs) == (plant.name, plant.inputs, plant.outputs)
    b = plant.bounds
    X = b[:, 0] + np.random.default_rng(0).random((50, 2)) * (b[:, 1] - b[:, 0])
    np.testing.assert_array_equal(wp.evaluate(X), plant.evaluate(X))
    rec.config({"case": {"name": "peaks20"}, "seed": 0})
    rec.close()
    b = R.read_run(tmp_path / "run.mcap").batches
    assert len(b) == 1 and b[0]["plant"] == plant.name
    np.testing.assert_array_equal(b[0]["inputs"], X)
    np.testing.assert_array_equal(b[0]["outputs"], plant.evaluate(X))


@pytest.mark.parametrize("keep", [0.97, 0.6, 0.3])
def test_truncated_file_gives_messages_before_the_cut(peaks_run, tmp_path, keep):
    path, report = peaks_run
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * keep)])
    before = _sha(cut)
    with pytest.warns(R.RecordWarning, match="cut short"):
        rec = R.read_run(cut)
    assert _sha(cut) == before  # never written
    assert not rec.complete and rec.warnings
    assert rec.config is not None
    full = R.read_run(path)
    n = len(rec.progress)
    assert [p["generation"] for p in rec.progress] == list(range(1, n + 1))
    np.testing.assert_array_equal(rec.elite_mse, full.elite_mse[:n])
    got, total = (sum(t["count"] for t in r.topics.values()) for r in (rec, full))
    assert got <= total if keep > 0.9 else got < total  # 97 %: only the summary is lost


def test_bad_files_give_clear_errors(tmp_path, peaks_run):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(R.RecordError, match="empty"):
        R.read_run(empty)
    foreign = tmp_path / "foreign.mcap"
    foreign.write_text("name,value\na,1\n")
    with pytest.raises(R.RecordError, match="not an MCAP file"):
        R.read_run(foreign)
    with pytest.raises(R.RecordError, match="does not exist|cannot read"):
        R.read_run(tmp_path / "missing.mcap")
    # an MCAP file of someone else's (JSON messages, no suite types)
    from mcap.writer import Writer

    other = tmp_path / "other.mcap"
    with open(other, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("Foo", "jsonschema", b"{}")
        cid = w.register_channel("/foo", "json", sid)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()
    with pytest.raises(R.RecordError, match="not a run record"):
        R.read_run(other)
    # the first bytes of a run record only
    head = tmp_path / "head.mcap"
    head.write_bytes(peaks_run[0].read_bytes()[:5])
    with pytest.raises(R.RecordError, match="cut short"):
        R.read_run(head)


def test_newer_record_version_is_refused(tmp_path):
    w = R.RecordWriter(tmp_path / "new.mcap")
    w.write("/run_config", {"header": {"stamp": {"sec": 1, "nanosec": 0}}, "json": json.dumps(
        {"record_format": "tilt-run-record", "record_version": 99, "case": {"name": "x"}})})
    w.close()
    with pytest.raises(R.RecordError, match="version 99, newer"):
        R.read_run(tmp_path / "new.mcap")


def test_unknown_schema_is_warned_and_skipped(peaks_run, tmp_path):
    """A channel with a schema the reader cannot decode: a warning naming it, the rest read."""
    from mcap.writer import Writer

    path, report = peaks_run
    out = tmp_path / "mixed.mcap"
    with open(path, "rb") as fh, open(out, "wb") as fo:
        reader = mcap_reader.make_reader(fh)
        summary = reader.get_summary()
        w = Writer(fo)
        w.start(profile="ros2")
        ids = {}
        for sch in summary.schemas.values():
            ids[sch.id] = w.register_schema(sch.name, sch.encoding, sch.data)
        chans = {c.id: w.register_channel(c.topic, c.message_encoding, ids[c.schema_id]) for c in
                 summary.channels.values()}
        odd = w.register_channel("/vendor/blob", "cdr", w.register_schema("vendor_msgs/msg/Blob", "ros2idl", b"?"))
        for i, (_, ch, m) in enumerate(reader.iter_messages()):
            w.add_message(chans[ch.id], m.log_time, m.data, m.publish_time)
            if i == 3:
                w.add_message(odd, m.log_time, b"\x00\x01\x00\x00", m.log_time)
        w.finish()
    with pytest.warns(R.RecordWarning, match="vendor_msgs/msg/Blob"):
        rec = R.read_run(out)
    assert rec.topics["/vendor/blob"]["count"] == 1
    assert rec.result["optimized"]["mse"] == report["optimized"]["mse"]
    assert len(rec.progress) == report["generations"]


def test_record_module_is_ros_free():
    code = ("import sys; import tilt_msgs_py.record as r; "
            "assert 'rclpy' not in sys.modules, 'record imports rclpy'; print('ok')")
    src = Path(__file__).resolve().parents[1] / "src"
    env_path = ":".join(str(src / p) for p in ("tilt_model", "tilt_surrogate", "tilt_optimizer", "tilt_msgs_py"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr


def _flip_inside_chunk(src: Path, dst: Path, k: int) -> int:
    """Copy ``src`` to ``dst`` with one byte flipped in the middle of chunk ``k`` (1-based)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    data = bytearray(src.read_bytes())
    with open(src, "rb") as fh:
        reader = StreamReader(fh, emit_chunks=True)
        seen = 0
        for r in reader.records:
            if isinstance(r, Chunk):
                seen += 1
                if seen == k:
                    end = reader._stream.count  # just after this chunk
                    break
    where = end - len(r.data) // 2
    data[where] ^= 0xFF
    dst.write_bytes(bytes(data))
    return where


def test_a_flipped_byte_inside_a_chunk_is_damage_not_a_good_record(peaks_run, tmp_path, capsys):
    """#13 item 1: a damaged chunk is named; the record is not complete; bag info exits
    non-zero; resume refuses."""
    from tilt_optimizer.app.cli import main
    from tilt_optimizer.run.resume import load_resume

    path, _ = peaks_run
    bad_dir = tmp_path / "bad"
    bad_dir.mkdir()
    _flip_inside_chunk(path, bad_dir / "run.mcap", 3)
    with pytest.warns(R.RecordWarning, match="damaged in chunk 3"):
        rec = R.read_run(bad_dir / "run.mcap")
    assert not rec.complete and rec.damaged.startswith("chunk 3") and rec.result is None
    assert 0 < rec.last_generation < 8  # the generations before the damaged chunk
    with pytest.raises(R.RecordError, match="damaged in chunk 3"):
        load_resume(bad_dir)
    assert main(["bag", "info", str(bad_dir / "run.mcap"), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["complete"] is False and out["damaged"].startswith("chunk 3")
    # bag replay too (session 11: it exited 0 and its JSON did not say)
    assert main(["bag", "replay", str(bad_dir / "run.mcap"), "--network", str(path.parent / "network.json"),
                 "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["complete"] is False and out["damaged"].startswith("chunk 3") and out["batches"]
    assert main(["optimize", "peaks20", "--resume", str(bad_dir), "--quiet"]) == 2
    assert "damaged in chunk 3" in capsys.readouterr().err
    # the first chunk (schemas and channels) damaged: an error naming it
    _flip_inside_chunk(path, bad_dir / "run.mcap", 1)
    with pytest.raises(R.RecordError, match="damaged in chunk 1"):
        R.read_run(bad_dir / "run.mcap")


def test_records_name_the_ros_distro_as_rosbag2_does(peaks_run, monkeypatch, tmp_path):
    """#13 item 15: a "rosbag2" metadata record with ROS_DISTRO, so `ros2 bag info` shows it."""
    path, _ = peaks_run
    meta = {m.name: m.metadata for m in mcap_reader.make_reader(open(path, "rb")).iter_metadata()}
    assert meta["rosbag2"]["ROS_DISTRO"] == "jazzy"
    monkeypatch.setenv("ROS_DISTRO", "kilted")
    w = R.RecordWriter(tmp_path / "x.mcap")
    w.write("/run_config", {"json": "{}"})
    w.close()
    meta = {m.name: m.metadata for m in mcap_reader.make_reader(open(tmp_path / "x.mcap", "rb")).iter_metadata()}
    assert meta["rosbag2"] == {"ROS_DISTRO": "kilted"}
