"""Issue 13, items 16, 17, 20, 24, 25, 26: what an adversarial user met at the command line
(a PNG written unasked, sizes that cannot fit, a kill just after the result, a swapped
network, crafted records, an infinite step), each refused or repaired with one clear line."""
import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from tilt_msgs_py import record as R
from tilt_optimizer.app.cli import main
from tilt_optimizer.run import memory
from tilt_optimizer.run.recorder import RunRecorder
from tilt_optimizer.run.runner import progress_printer, run_case
from tilt_optimizer.run.settings import RunOutput, RunSettings, SettingsError
from runs import run as run_shorthand

mcap_reader = pytest.importorskip("mcap.reader")
mcap_ros2_decoder = pytest.importorskip("mcap_ros2.decoder")


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(scope="module")
def peaks_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("defects2")
    for seed in (1, 2):
        run_shorthand("peaks20", seed=seed, generations=5, particles=6, random_draws=3, figures=False,
                      out_dir=root / f"s{seed}")
    return root / "s1", root / "s2"


@pytest.fixture(scope="module")
def vdp_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("vdp") / "run"
    run_shorthand("vanderpol", seed=1, generations=3, particles=4, random_draws=2, figures=False, out_dir=out)
    return out


# ------------------------------------------------------------------ crafted records
def _todict(o):
    if hasattr(o, "__slots__"):
        return {k: _todict(getattr(o, k)) for k in o.__slots__}
    if isinstance(o, (list, tuple)):
        return [_todict(v) for v in o]
    return o


STOP = object()


def _craft(src: Path, dst: Path, edit) -> Path:
    """Copy the record ``src`` to ``dst`` message by message through ``edit(topic, msg)``,
    which returns the (changed) message, None to drop it, or STOP to end the file there."""
    with open(src, "rb") as fh:
        reader = mcap_reader.make_reader(fh, decoder_factories=[mcap_ros2_decoder.DecoderFactory()])
        msgs = list(reader.iter_decoded_messages(log_time_order=False))
    dst.parent.mkdir(parents=True, exist_ok=True)
    w = R.RecordWriter(dst)
    for schema, channel, message, decoded in msgs:
        out = edit(channel.topic, _todict(decoded))
        if out is STOP:
            break
        if out is not None:
            w.write(channel.topic, out, message.log_time, type_name=schema.name)
    w.close()
    return dst


def _cut_after_state(n: int, change=None):
    """An edit that keeps the record up to its n-th /optimizer_state (a killed run), with
    ``change(topic, msg, state_index)`` applied to what is kept."""
    seen = {"states": 0}

    def edit(topic, msg):
        if seen["states"] >= n:
            return STOP
        if topic == "/optimizer_state":
            seen["states"] += 1
        return change(topic, msg, seen["states"]) if change else msg

    return edit


# ------------------------------------------------------------------ item 16
def test_bag_compare_without_png_writes_no_file(peaks_runs, tmp_path, monkeypatch, capsys):
    here = tmp_path / "cwd"
    here.mkdir()
    monkeypatch.chdir(here)
    code, out, _ = _cli(capsys, "bag", "compare", str(peaks_runs[0]), str(peaks_runs[1]))
    assert code == 0 and "optimized_mse" in out and "curves:" not in out
    code, out, _ = _cli(capsys, "bag", "compare", str(peaks_runs[0]), str(peaks_runs[1]), "--json")
    assert code == 0 and json.loads(out)["png"] is None
    assert list(here.iterdir()) == []
    png = tmp_path / "asked.png"  # with --png it still writes where it is told
    code, out, _ = _cli(capsys, "bag", "compare", str(peaks_runs[0]), str(peaks_runs[1]), "--png", str(png))
    assert code == 0 and png.stat().st_size > 1000 and list(here.iterdir()) == []


# ------------------------------------------------------------------ item 17
@pytest.mark.parametrize("flag, value", [("--samples", "1000000000"), ("--particles", "1000000000"),
                                         ("--random-draws", "1000000000")])
def test_sizes_that_cannot_fit_are_refused_with_the_figure(flag, value, tmp_path, capsys):
    out = tmp_path / "run"
    code, _, err = _cli(capsys, "optimize", "peaks20", flag, value, "--out", str(out), "--quiet")
    line = _one_line(err)
    assert code == 2 and "of memory" in line and "available" in line and "B" in line, line
    assert not out.exists()


def test_a_study_with_a_size_that_cannot_fit_is_refused_before_its_folder(tmp_path, capsys):
    out = tmp_path / "study"
    code, _, err = _cli(capsys, "study", "--samples-list", "10,1000000000", "--particles-list", "5", "--repeats", "1",
                        "--generations", "2", "--out", str(out), "--quiet")
    assert code == 2 and "N = 1000000000 samples" in _one_line(err) and "of memory" in err
    assert not out.exists()


def test_memory_check_covers_run_case_itself(monkeypatch, tmp_path):
    """The optimizer node's RunCase path: settings built without resolve() are refused by
    run_case before a folder exists, naming the estimate."""
    case = RunSettings.resolve("peaks20").case
    huge = RunSettings(case=case, samples=10 ** 6, particles=20, generations=2)
    with pytest.raises(SettingsError, match=r"need about .* TB of memory"):
        run_case(huge, RunOutput(folder=tmp_path / "r"))
    assert not (tmp_path / "r").exists()
    monkeypatch.setattr(memory, "available_bytes", lambda: 10 ** 6)  # a 1 MB machine
    with pytest.raises(SettingsError, match=r"this machine has 1 MB available"):
        RunSettings.resolve("peaks20")


@pytest.mark.parametrize("samples, particles, draws, upper", [
    (120, 3, 1, 3.0),  # the N x N arrays dominate: the estimate is close (about 2x)
    (40, 6, 3, 12.0),  # small: the plant allowance (8 kB a point, for the XV-15) dominates
])
def test_memory_estimate_bounds_the_measured_peak(samples, particles, draws, upper):
    settings = RunSettings.resolve("peaks20", samples=samples, particles=particles, generations=1,
                                   random_draws=draws)
    plant = settings.case.plant()
    est = memory.estimate_run_bytes(samples=samples, particles=particles, input_dim=plant.input_dim,
                                    output_dim=plant.output_dim, grid_shape=settings.case.grid_shape,
                                    generations=1, random_draws=draws, max_neurons=samples - 1,
                                    width=settings.width)
    tracemalloc.start()
    try:
        run_case(settings, RunOutput(write=False), model=plant)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert 1.0 <= est / peak <= upper, (est, peak)


# ------------------------------------------------------------------ item 26
@pytest.mark.parametrize("step", ["inf", "nan", "0", "-1e-3"])
def test_a_step_that_is_not_finite_and_positive_is_refused_by_the_parser(step, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["optimize", "peaks20", "--step", step, "--out", str(tmp_path / "r")])
    assert e.value.code == 2 and "--step" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_an_out_of_range_step_is_refused_before_the_folder_and_a_rerun_works(tmp_path, capsys):
    out = tmp_path / "r"
    code, _, err = _cli(capsys, "optimize", "peaks20", "--step", "1e300", "--out", str(out), "--quiet")
    assert code == 2 and "--step" in _one_line(err) and "(0, 100]" in err
    assert not out.exists()
    for bad in (float("inf"), float("nan"), 1e300, 0.0):  # the node's path: RunSettings itself
        with pytest.raises(SettingsError, match="finite number in"):
            RunSettings.resolve("peaks20", step=bad)
    code, _, err = _cli(capsys, "optimize", "peaks20", "--step", "1.5", "--generations", "2", "--particles", "4",
                        "--random-draws", "2", "--no-figures", "--no-record", "--out", str(out), "--quiet")
    assert code == 0, err
    assert json.loads((out / "report.json").read_text())["rk4_step"] == 1.5


@pytest.mark.parametrize("bounds", ["0,inf;0,1", "0,1;nan,1", "-1e308,1e308;0,1"])
def test_bounds_that_are_not_finite_are_refused(bounds, tmp_path, monkeypatch, capsys):
    (tmp_path / "uplant_h8.py").write_text("def f(X):\n    return X[:, 0] * X[:, 1]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    code, _, err = _cli(capsys, "optimize", "uplant_h8:f", f"--bounds={bounds}", "--out", str(tmp_path / "r"),
                        "--quiet")
    assert code == 2 and "finite" in _one_line(err)
    assert not (tmp_path / "r").exists()


# ------------------------------------------------------------------ item 20
def test_every_file_is_in_place_before_the_record_says_finished(tmp_path, monkeypatch):
    """The kill point of the issue: just after /run_result is written. By then report.json
    (whole) and every other file must exist."""
    seen = {}
    original = RunRecorder.result

    def result(self, report, **kw):
        folder = Path(report["run_dir"])
        seen["missing"] = [f for f in ("network.json", "network_random.json", "pattern.csv", "report.json",
                                       *report.get("figures", [])) if not (folder / f).exists()]
        seen["report"] = json.loads((folder / "report.json").read_text()) if (folder / "report.json").exists() else None
        return original(self, report, **kw)

    monkeypatch.setattr(RunRecorder, "result", result)
    report = run_shorthand("peaks20", seed=2, generations=3, particles=4, random_draws=2, out_dir=tmp_path / "r")
    assert seen["missing"] == [] and "field.png" in report["figures"]
    assert seen["report"]["optimized"]["mse"] == report["optimized"]["mse"]
    assert not list((tmp_path / "r").glob(".*tmp"))  # the atomic write leaves no temporary file


def test_resume_rebuilds_the_files_of_a_finished_record(tmp_path, capsys):
    out = tmp_path / "r"
    first = run_shorthand("peaks20", seed=5, generations=4, particles=4, random_draws=2, out_dir=out)
    # killed just after the record said finished (as older versions wrote it): no report, no PNGs
    for name in ["report.json", "network.json", *first["figures"]]:
        (out / name).unlink()
    code, _, err = _cli(capsys, "optimize", "peaks20", "--out", str(out), "--quiet")  # a plain rerun says how
    assert code == 2 and f"--resume {out}" in _one_line(err)
    code, stdout, err = _cli(capsys, "optimize", "peaks20", "--resume", str(out), "--json", "--quiet")
    assert code == 0, err
    again = json.loads((out / "report.json").read_text())
    assert json.loads(stdout)["optimized"] == again["optimized"]
    for key in ("optimized", "baselines", "evaluations", "network"):
        assert again[key] == first[key], key
    assert again["figures"] == first["figures"] and all((out / f).exists() for f in first["figures"])
    assert (out / "network.json").exists()
    assert R.read_run(out / "run.mcap").result["optimized"] == first["optimized"]
    # with every file in place, a finished run is still refused, in one line
    code, _, err = _cli(capsys, "optimize", "peaks20", "--resume", str(out), "--quiet")
    assert code == 2 and "finished run" in _one_line(err)


# ------------------------------------------------------------------ item 24
@pytest.fixture(scope="module")
def short_period_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sp") / "run"
    run_shorthand("xv15-short-period", seed=1, generations=2, particles=4, random_draws=2, figures=False,
                  record=False, out_dir=out)
    return out


def _copy_run(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


def test_simulate_refuses_a_network_with_swapped_inputs(short_period_run, tmp_path, capsys):
    run = _copy_run(short_period_run, tmp_path / "swapped")
    net = json.loads((run / "network.json").read_text())
    net["inputs"] = [net["inputs"][1], net["inputs"][0], net["inputs"][2]]  # q, w, delta_lon
    (run / "network.json").write_text(json.dumps(net))
    code, _, err = _cli(capsys, "simulate", "short-period", "--run", str(run), "--quiet")
    line = _one_line(err)
    assert code == 2 and str(run / "network.json") in line and "['q', 'w', 'delta_lon']" in line, line
    assert not list(run.glob("short_period*"))  # refused before any simulation or record


def test_simulate_refuses_a_two_input_network_at_once_naming_the_file(short_period_run, tmp_path, capsys):
    from tilt_surrogate.rbf import RBFNetwork

    run = _copy_run(short_period_run, tmp_path / "two")
    X = np.random.default_rng(0).uniform(-1, 1, size=(12, 2))
    net = RBFNetwork(spread=0.5).fit(X, np.column_stack([X.sum(axis=1), X[:, 0]]), bounds=[(-1, 1), (-1, 1)],
                                     input_names=["w", "q"], output_names=["w_dot", "q_dot"])
    net.save(run / "network_random.json")
    code, _, err = _cli(capsys, "simulate", "short-period", "--run", str(run), "--quiet")
    line = _one_line(err)
    assert code == 2 and str(run / "network_random.json") in line and "inputs" in line, line
    assert not list(run.glob("short_period*"))


# ------------------------------------------------------------------ item 25
def test_replay_caps_the_step_count_of_a_crafted_time_response(vdp_run, tmp_path, capsys):
    def edit(topic, msg):
        if topic == "/run_result":
            rep = json.loads(msg["json"])
            rep["time_response"].update(dt_s=1e-5, t_end_s=1e3)
            msg["json"] = json.dumps(rep)
        return msg

    bad = _craft(vdp_run / "run.mcap", tmp_path / "slow.mcap", edit)
    code, _, err = _cli(capsys, "bag", "replay", str(bad))
    line = _one_line(err)
    assert code == 2 and str(bad) in line and "RK4 steps" in line and "at most 100000" in line, line


def test_replay_refuses_a_time_response_that_disagrees_with_the_history(vdp_run, tmp_path, capsys):
    def edit(topic, msg):
        if topic == "/run_result":
            rep = json.loads(msg["json"])
            rep["time_response"]["dt_s"] = 0.02  # half the recorded steps
            msg["json"] = json.dumps(rep)
        return msg

    bad = _craft(vdp_run / "run.mcap", tmp_path / "short.mcap", edit)
    code, _, err = _cli(capsys, "bag", "replay", str(bad))
    assert code == 2 and "/time_history has 3000" in _one_line(err)


def test_a_list_valued_run_result_is_one_clear_error(peaks_runs, tmp_path, capsys):
    def edit(topic, msg):
        if topic == "/run_result":
            msg["json"] = "[1, 2, 3]"
        return msg

    bad = _craft(peaks_runs[0] / "run.mcap", tmp_path / "list" / "run.mcap", edit)
    for argv in (["bag", "info", str(bad)], ["bag", "replay", str(bad)],
                 ["bag", "compare", str(bad), str(peaks_runs[1])],
                 ["optimize", "peaks20", "--resume", str(bad.parent), "--quiet"]):
        code, _, err = _cli(capsys, *argv)
        line = _one_line(err)
        assert code == 2 and str(bad) in line and "/run_result" in line and "JSON array" in line, (argv, line)
    with pytest.raises(R.RecordError, match="json field of /run_result"):
        R.read_run(bad)


def _resume_error(capsys, path: Path) -> str:
    code, _, err = _cli(capsys, "optimize", "peaks20", "--resume", str(path.parent), "--quiet")
    assert code == 2
    return _one_line(err)


def test_a_swarm_state_of_the_wrong_shape_is_refused_naming_the_field(peaks_runs, tmp_path, capsys):
    src = peaks_runs[0] / "run.mcap"
    good = _craft(src, tmp_path / "good" / "run.mcap", _cut_after_state(3))
    assert R.read_run(good).result is None and max(R.read_run(good).states) == 3

    def short_velocities(topic, msg, k):
        if topic == "/optimizer_state" and k == 3:
            dims = msg["layout"]["dim"]
            sizes = [d["stride"] for d in dims]
            off = sum(sizes[:1])  # velocities follow the positions
            D = dims[1]["stride"] // dims[1]["size"]
            msg["data"] = list(msg["data"][:off]) + list(msg["data"][off + D:])
            dims[1]["size"] -= 1
            dims[1]["stride"] -= D
        return msg

    bad = _craft(src, tmp_path / "shape" / "run.mcap", _cut_after_state(3, short_velocities))
    line = _resume_error(capsys, bad)
    assert "velocities" in line and "generation 3" in line and str(tmp_path / "shape") in line, line
    # the unchanged cut record still resumes (the check refuses only what is wrong)
    code, _, err = _cli(capsys, "optimize", "peaks20", "--resume", str(good.parent), "--quiet", "--no-figures")
    assert code == 0, err


def test_a_swarm_state_outside_the_box_is_refused(peaks_runs, tmp_path, capsys):
    def far_out(topic, msg, k):
        if topic == "/optimizer_state" and k == 3:
            data = np.array(msg["data"], dtype=float)
            data[0] = 1e231  # the decoded value of the flipped bytes
            msg["data"] = data
        return msg

    bad = _craft(peaks_runs[0] / "run.mcap", tmp_path / "far" / "run.mcap", _cut_after_state(3, far_out))
    line = _resume_error(capsys, bad)
    assert "positions" in line and "[0, 1]" in line, line


@pytest.mark.parametrize("info, needle", [
    ('"rng_state"', "info_json field of /optimizer_progress (generation 3) holds a JSON string"),
    (None, "rng_state is not a numpy bit-generator state"),
])
def test_a_damaged_generator_state_is_refused(info, needle, peaks_runs, tmp_path, capsys):
    def damage(topic, msg, k):
        if topic == "/optimizer_progress" and msg["generation"] == 3:
            if info is None:
                d = json.loads(msg["info_json"])
                d["rng_state"] = "not a state"
                msg["info_json"] = json.dumps(d)
            else:
                msg["info_json"] = info
        return msg

    bad = _craft(peaks_runs[0] / "run.mcap", tmp_path / "rng" / "run.mcap", _cut_after_state(3, damage))
    line = _resume_error(capsys, bad)
    assert needle in line and str(bad.parent) in line, line


def test_a_model_batch_whose_sizes_disagree_is_refused(peaks_runs, tmp_path, capsys):
    def edit(topic, msg):
        if topic == "/model_batches":
            msg["rows"] = int(msg["rows"]) + 1
        return msg

    bad = _craft(peaks_runs[0] / "run.mcap", tmp_path / "rows.mcap", edit)
    code, _, err = _cli(capsys, "bag", "info", str(bad))
    line = _one_line(err)
    assert code == 2 and "inputs field of /model_batches" in line and str(bad) in line, line


# ------------------------------------------------------------------ progress printer
def test_progress_printer_writes_to_the_stderr_of_the_moment(capsys):
    show = progress_printer(4)
    show(1, {"elite_mse": 0.5, "mean_mse": 1.0, "wall_s": 0.1})
    err = capsys.readouterr().err
    assert "generation    1/4" in err and "elite MSE 5.0000e-01" in err


def test_native_writes_to_stdout_go_to_stderr_while_ros_work_runs():
    """Fast DDS logs transport errors to std::cout (file descriptor 1), e.g. with a small
    /dev/shm; `tiltrotor launch --json` and `fly --processes --json` keep stdout one JSON
    document by pointing descriptor 1 at stderr while the ROS work runs."""
    import subprocess
    import sys

    code = ("import os\n"
            "from tilt_optimizer.app.common import native_stdout_to_stderr\n"
            "with native_stdout_to_stderr():\n"
            "    os.write(1, b'[RTPS_TRANSPORT_SHM Error] Failed to create segment\\n')\n"
            "    print('a progress line')\n"
            "print('{\"ok\": true}')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout == '{"ok": true}\n'
    assert "RTPS_TRANSPORT_SHM" in r.stderr and "a progress line" in r.stderr


# ------------------------------------------------------------------ session 10, from outside
def test_a_generation_number_past_the_runs_is_refused_at_once(peaks_runs, tmp_path, capsys):
    """A record whose generation 3 reads 2**31 - 1 made --resume build a list of that
    length (all the memory, then the OOM killer); it is refused naming the generation."""
    def relabel(topic, msg, k):
        if topic == "/optimizer_progress" and msg["generation"] == 3:
            msg["generation"] = 2**31 - 1
        return msg

    bad = _craft(peaks_runs[0] / "run.mcap", tmp_path / "huge" / "run.mcap", _cut_after_state(3, relabel))
    line = _resume_error(capsys, bad)
    assert "generation 2147483647" in line and "outside the run's 1..5" in line, line


def test_a_damaged_run_record_is_never_passed_over_for_an_older_one(peaks_runs, tmp_path, capsys):
    """A damaged run.mcap beside an older run.interrupted.mcap was resumed from the older
    one without a word (15 generations lost in the tester's case); it is refused."""
    folder = tmp_path / "fb"
    _craft(peaks_runs[0] / "run.mcap", folder / "run.interrupted.mcap", _cut_after_state(2))
    good = _craft(peaks_runs[0] / "run.mcap", folder / "run.mcap", _cut_after_state(4))
    data = bytearray(good.read_bytes())
    data[len(data) // 2:len(data) // 2 + 8] = b"\xff" * 8
    good.write_bytes(bytes(data))
    line = _resume_error(capsys, good)
    assert "damaged" in line and str(good) in line, line
    assert (folder / "run.interrupted.mcap").exists()  # nothing renamed


def test_a_stub_run_record_falls_back_and_says_so_and_an_empty_one_points_to_force(peaks_runs, tmp_path,
                                                                                   capsys):
    folder = tmp_path / "stub"
    _craft(peaks_runs[0] / "run.mcap", folder / "run.interrupted.mcap", _cut_after_state(3))
    (folder / "run.mcap").write_bytes(b"")  # a resume killed in its first second
    code, out, err = _cli(capsys, "optimize", "peaks20", "--resume", str(folder), "--quiet", "--no-figures",
                          "--json")
    assert code == 0, err
    assert "is empty (0 bytes)" in err and "resuming from" in err and "run.interrupted.mcap instead" in err
    assert json.loads(out)["resumed_from_generation"] == 3
    # the new record names the file it resumed from, not the stub set aside (session 11: it
    # named the renamed 0-byte stub, run.interrupted.1.mcap)
    resumed = R.read_run(folder / "run.mcap").config["resumed"]
    assert resumed == {"from_generation": 3, "interrupted_file": "run.interrupted.mcap",
                       "stub_set_aside": "run.interrupted.1.mcap"}, resumed
    assert (folder / "run.interrupted.1.mcap").stat().st_size == 0
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "run.mcap").write_bytes(b"")
    line = _resume_error(capsys, alone / "run.mcap")
    assert "is empty (0 bytes)" in line and "--force" in line, line


def test_a_folder_with_an_empty_run_record_points_to_force_not_resume(tmp_path, capsys):
    """A run killed in its first second leaves an empty run.mcap: the refusal sent the user
    to --resume, which then said the record is empty; it names --force only."""
    folder = tmp_path / "k3"
    folder.mkdir()
    (folder / "run.mcap").write_bytes(b"")
    code, _, err = _cli(capsys, "optimize", "peaks20", "--out", str(folder), "--quiet")
    assert code == 2 and "--force" in err and "--resume" not in err, err


def test_a_user_plant_changed_since_the_run_is_not_resumed(tmp_path, monkeypatch, capsys):
    """From outside (session 10): a module:function plant edited between the run and its
    --resume continued the swarm on the new values (the record then mixed two plants); the
    resume now re-evaluates the recorded validation grid and refuses when it differs."""
    (tmp_path / "s10plants.py").write_text(
        "import numpy as np\n\ndef good(X):\n    return np.sin(3 * X[:, 0]) + X[:, 1] ** 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    args = ["--bounds", "0,1;-2,2", "--samples", "8", "--generations", "6", "--particles", "4",
            "--random-draws", "2", "--quiet", "--no-figures"]
    full = tmp_path / "full"
    assert _cli(capsys, "optimize", "s10plants:good", *args, "--out", str(full))[0] == 0
    cut = _craft(full / "run.mcap", tmp_path / "cut" / "run.mcap", _cut_after_state(3))
    import s10plants

    same = s10plants.good
    monkeypatch.setattr(s10plants, "good", lambda X: same(X) + 0.01)  # the user's edit
    code, _, err = _cli(capsys, "optimize", "s10plants:good", "--resume", str(cut.parent), "--quiet",
                        "--no-figures")
    assert code == 2 and "the plant gives other values than the recorded ones" in err, err
    monkeypatch.setattr(s10plants, "good", same)  # the unchanged plant resumes
    code, out, err = _cli(capsys, "optimize", "s10plants:good", "--resume", str(cut.parent), "--quiet",
                          "--no-figures", "--json")
    assert code == 0, err
    assert json.loads(out)["optimized"]["mse"] == json.loads((full / "report.json").read_text())["optimized"]["mse"]


def test_bag_info_flags_a_generation_past_the_runs(peaks_runs, tmp_path, capsys):
    """bag info printed "generations recorded: 2147483647 of 5" for the crafted record of
    test_a_generation_number_past_the_runs_is_refused_at_once; it is reported damaged."""
    def relabel(topic, msg, k):
        if topic == "/optimizer_progress" and msg["generation"] == 3:
            msg["generation"] = 2**31 - 1
        return msg

    bad = _craft(peaks_runs[0] / "run.mcap", tmp_path / "huge2" / "run.mcap", _cut_after_state(3, relabel))
    code, _, err = _cli(capsys, "bag", "info", str(bad))
    assert code == 1 and "generation 2147483647 is outside the run's 1..5" in err, err
