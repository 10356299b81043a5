"""What an outside tester met in session 8 (the closing note of issue 10 lists them): seeds
past uint32, options checked only after the work, a failed fly that blocked its retry,
another run's figures left beside a --force run, network files of impossible versions,
rosbag2 folders, and messages naming options a command does not have."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tilt_model import cli as model_cli
from tilt_optimizer.app.cli import main
from tilt_surrogate.rbf import NetworkFileError, RBFNetwork
from runs import run as run_shorthand


def _cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def peaks_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("outside") / "run"
    run_shorthand("peaks20", seed=1, generations=3, particles=4, random_draws=2, figures=True, out_dir=out)
    return out


@pytest.mark.parametrize("argv", [
    ["optimize", "peaks20", "--seed", "-1"],
    ["optimize", "peaks20", "--seed", str(2**32)],
    ["launch", "peaks20", "--seed", "99999999999999999999999"],
    ["study", "--seed", "-1"],
    ["simulate", "short-period", "--seed", "-1"],
    ["fly", "conversion", "--seed", "-1"],
    ["launch", "peaks20", "--timeout", "0"],
])
def test_seeds_and_limits_are_refused_by_the_parser_before_any_work(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2
    opt = argv[-2]
    assert f"argument {opt}: {opt} must be" in err, err
    assert not any(tmp_path.iterdir())  # no folder made, nothing started


@pytest.mark.parametrize("step", ["-1", "0", "200"])
def test_a_step_outside_its_range_names_the_range_it_has(step, capsys, tmp_path):
    try:
        code = main(["optimize", "peaks20", "--step", step, "--out", str(tmp_path / "r"), "--quiet"])
    except SystemExit as e:  # <= 0 by the parser, above 100 by RunSettings (one line)
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and "(0, 100]" in err and "inf" not in err
    assert not (tmp_path / "r").exists()


def test_trim_refuses_a_non_finite_elevator_gearing(capsys):
    assert model_cli.main(["trim", "--nacelle-deg", "30", "--airspeed-mps", "60",
                           "--elevator-gearing", "inf", "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.strip() == ("tiltrotor trim: error: --elevator-gearing must be a finite number "
                                         "within -10..10 deg per deg, got inf")


def test_a_failed_trim_is_reported_as_strict_json(capsys, monkeypatch):
    import tilt_model.xv15 as xv15

    class NoTrim:
        converged, message = False, "no trim: the rotor inflow did not converge"

        def to_dict(self):
            return {"converged": False, "residual": float("inf"), "controls": {"delta_ele": float("nan")}}

    monkeypatch.setattr(xv15, "trim", lambda *a, **k: NoTrim())
    assert model_cli.main(["trim", "--nacelle-deg", "30", "--airspeed-mps", "60", "--json"]) == 1
    out, err = capsys.readouterr()
    doc = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-standard JSON token {c}"))
    assert doc["residual"] is None and doc["controls"]["delta_ele"] is None
    assert err.strip().endswith("tiltrotor trim: no trim: the rotor inflow did not converge")


def test_trim_corridor_does_not_silently_drop_a_point_or_a_gearing(capsys):
    assert model_cli.main(["trim", "--corridor", "--nacelle-deg", "45", "--airspeed-mps", "70"]) == 2
    err = capsys.readouterr().err
    assert "drop --nacelle-deg and --airspeed-mps" in err and "trimming" not in err
    assert model_cli.main(["trim", "--corridor", "--elevator-gearing", "nan"]) == 2
    assert "drop --elevator-gearing" in capsys.readouterr().err


def test_field_checks_its_output_paths_before_computing(capsys, tmp_path):
    csv = tmp_path / "f.csv"
    code = model_cli.main(["field", "--nx", "5", "--ny", "5", "--csv", str(csv),
                           "--png", str(tmp_path / "nodir" / "f.png")])
    err = capsys.readouterr().err
    assert code == 2 and "folder" in err and "does not exist" in err and "trimming" not in err
    assert not csv.exists()


def test_a_failed_fly_writes_nothing_so_the_retry_is_not_blocked(peaks_run, capsys, tmp_path):
    out = tmp_path / "fly"
    code, _, err = _cli(capsys, "fly", "conversion", "--network", str(peaks_run / "network.json"),
                        "--out", str(out))
    assert code == 2 and f"--network {peaks_run / 'network.json'} must map" in err
    assert "training" not in err and "trimming" not in err
    assert not out.exists()


def test_force_without_figures_removes_the_earlier_runs_figures(peaks_run, tmp_path):
    folder = tmp_path / "rf"
    shutil.copytree(peaks_run, folder)
    old_figures = sorted(p.name for p in folder.glob("*.png"))
    assert "field.png" in old_figures
    (folder / "notes.txt").write_text("mine")  # not a file of the suite: kept
    rc = main(["optimize", "vanderpol", "--seed", "2", "--generations", "2", "--particles", "4",
               "--random-draws", "2", "--no-figures", "--out", str(folder), "--force", "--quiet"])
    assert rc == 0
    assert "vanderpol" in (folder / "report.json").read_text()
    assert not list(folder.glob("*.png"))
    assert (folder / "notes.txt").read_text() == "mine"


def test_force_without_a_record_removes_the_earlier_runs_record(peaks_run, capsys, tmp_path):
    folder = tmp_path / "rr"
    shutil.copytree(peaks_run, folder)
    rc = main(["optimize", "vanderpol", "--seed", "2", "--generations", "2", "--particles", "4",
               "--random-draws", "2", "--no-figures", "--no-record", "--out", str(folder), "--force", "--quiet"])
    assert rc == 0 and not (folder / "run.mcap").exists()
    code, _, err = _cli(capsys, "bag", "info", str(folder))
    assert code == 2 and "without run.mcap or any .mcap file" in err


@pytest.mark.parametrize("argv", [["study", "peaks20", "--methods", "dpsork", "--seeds", "2"],
                                  ["study", "--repeats", "3"]])
def test_a_study_does_not_run_seeds_past_uint32(argv, capsys):
    code, _, err = _cli(capsys, *argv, "--seed", str(2**32 - 1))
    assert code == 2 and "past 4294967295" in err


def test_launch_into_a_full_folder_is_refused_before_nodes_start_without_foreign_options(peaks_run, capsys):
    code, _, err = _cli(capsys, "launch", "peaks20", "--generations", "2", "--particles", "4",
                        "--out", str(peaks_run))
    assert code == 2
    line = err.strip().splitlines()[-1]
    assert "already holds files" in line and "tiltrotor launch writes a new or empty folder" in line
    assert len(err.strip().splitlines()) == 1  # refused before any node was started (they log)


@pytest.mark.parametrize("version, why", [(0, "whole number >= 1"), (-3, "whole number >= 1"),
                                          (True, "whole number >= 1"), (1, "version 2 fields")])
def test_network_files_of_impossible_versions_are_refused(peaks_run, tmp_path, version, why):
    data = json.loads((peaks_run / "network.json").read_text())
    data.setdefault("input_scale", [1.0, 1.0])  # per-input width factors: a version-2 field
    data["version"] = version
    f = tmp_path / "net.json"
    f.write_text(json.dumps(data))
    with pytest.raises(NetworkFileError, match=why):
        RBFNetwork.load(f)


def test_network_files_with_foreign_basis_huge_weights_or_deep_nesting_are_refused(peaks_run, tmp_path):
    data = json.loads((peaks_run / "network.json").read_text())
    f = tmp_path / "net.json"
    for change, why in ((lambda d: d.update(basis="multiquadric"), "Gaussian networks only"),
                        (lambda d: d["weights"][0].__setitem__(0, 1e308), "beyond")):
        d = json.loads(json.dumps(data))
        change(d)
        f.write_text(json.dumps(d))
        with pytest.raises(NetworkFileError, match=why):
            RBFNetwork.load(f)
    f.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(NetworkFileError, match=f"{f}.*nested too deeply"):
        RBFNetwork.load(f)
    f.write_text("[1, 2]")
    with pytest.raises(NetworkFileError, match="JSON array, not an object"):
        RBFNetwork.load(f)


def test_bag_info_reads_a_rosbag2_folder(peaks_run, capsys, tmp_path):
    bag = tmp_path / "mybag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    shutil.copy(peaks_run / "run.mcap", bag / "mybag_0.mcap")
    code, out, err = _cli(capsys, "bag", "info", str(bag), "--json")
    assert code == 0, err
    assert json.loads(out)["config"]["seed"] == 1
    shutil.copy(peaks_run / "run.mcap", bag / "mybag_1.mcap")
    code, _, err = _cli(capsys, "bag", "info", str(bag))
    assert code == 2 and "holds 2 .mcap files" in err


def test_an_input_outside_its_range_is_named_without_a_unit_dash():
    from tilt_model.plant import PlantError
    from tilt_model.plants import get_plant

    p = get_plant("peaks")
    with pytest.raises(PlantError) as e:
        p.evaluate_batch(np.array([[1e300, 20.0]]))
    assert "-," not in str(e.value) and "is 1e+300, outside" in str(e.value)


def test_method_study_refuses_an_empty_method_list(capsys):
    code, _, err = _cli(capsys, "study", "--methods", "", "peaks20", "--seeds", "2")
    assert code == 2 and "--methods names no method" in err



def test_bag_info_says_finished_or_where_a_cut_run_resumes(peaks_run, capsys):
    cut = Path(__file__).parent / "data" / "run_v1_peaks20_seed5_cut_at_gen3.mcap"
    for path, want in ((peaks_run, "generations recorded: 3 of 3 (finished)"),
                       (cut, "(resumable from 3)")):
        code, out, _ = _cli(capsys, "bag", "info", str(path))
        assert want in out, out


def test_an_empty_batch_is_an_empty_answer_from_every_plant_and_outputs_are_named_once():
    from tilt_model.plant import PlantError
    from tilt_model.plants import get_plant

    for name in ("xv15-early", "xv15", "peaks"):  # xv15 said "solve_rotor needs at least two rotors"
        p = get_plant(name)
        res = p.evaluate_batch(np.empty((0, p.input_dim)))
        assert res.outputs.shape == (0, p.output_dim) and res.ok.shape == (0,) and res.messages == []
    with pytest.raises(PlantError, match=r"output\(s\) \['z'\] named more than once"):
        get_plant("peaks").output_index(["z", "z"])


def test_replay_via_the_node_refuses_a_bad_network_before_starting_a_node(peaks_run, capfd, tmp_path):
    code = main(["bag", "replay", str(peaks_run), "--network", str(tmp_path / "missing.json"), "--via-node"])
    err = capfd.readouterr().err  # file-descriptor level: a node's ROS log lines would show here
    assert code == 2 and len(err.strip().splitlines()) == 1 and "cannot read network file" in err, err
