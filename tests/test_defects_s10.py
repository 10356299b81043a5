"""Defects fixed in session 10 (the closing note lists them), each with a test that fails
on the earlier code."""
import json
from pathlib import Path

import pytest

SMALL = ["--generations", "3", "--particles", "4", "--random-draws", "3", "--quiet"]


def _cli(capsys, *argv):
    from tilt_optimizer.app.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_figure_that_fails_leaves_the_figures_written_before_it_in_the_report(tmp_path, capsys, monkeypatch):
    """The report listed figures=[] after a figure error although field.png was written."""
    from matplotlib.figure import Figure

    real = Figure.savefig

    def savefig(self, fname, *a, **kw):
        if str(fname).endswith("error_map.png"):
            raise OSError("disk full (test)")
        return real(self, fname, *a, **kw)

    monkeypatch.setattr(Figure, "savefig", savefig)
    out = tmp_path / "run"
    code, _, err = _cli(capsys, "optimize", "peaks20", *SMALL, "--out", str(out))
    assert code == 0, err
    assert "the figures could not be drawn" in err
    report = json.loads((out / "report.json").read_text())
    assert report["figures"] == ["field.png"] and "disk full (test)" in report["figure_error"]
    assert (out / "field.png").stat().st_size > 0 and not (out / "error_map.png").exists()


def test_a_damaged_summary_section_is_reported(tmp_path, capsys):
    """An MCAP file whose summary section (indexes, statistics) is damaged read as intact:
    the footer's summary CRC is now checked; every message is still read."""
    import struct
    import warnings
    from pathlib import Path

    from tilt_msgs_py.record import read_run

    src = Path(__file__).resolve().parent.parent / "bags" / "peaks20_seed1_g20.mcap"
    data = bytearray(src.read_bytes())
    _op, _len, summary_start, summary_offset_start, crc = struct.unpack("<BQQQI", data[-37:-8])
    assert crc != 0 and 0 < summary_start < summary_offset_start
    mid = (summary_start + summary_offset_start) // 2
    data[mid:mid + 8] = bytes(b ^ 0xFF for b in data[mid:mid + 8])
    bad = tmp_path / "bad_summary.mcap"
    bad.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        good, damaged = read_run(src), read_run(bad)
    assert good.damaged is None
    assert damaged.damaged.startswith("the summary section") and len(damaged.log_times) == len(good.log_times)
    code, _, err = _cli(capsys, "bag", "info", str(bad))
    assert code == 1 and "damaged in the summary section" in err


def test_the_parameter_study_reports_the_cases_weighted_mse(tmp_path, capsys):
    """From outside (session 10): the study built its problem without the case's output
    weights, so for xv15-short-period it reported 967 where tiltrotor optimize reports 0.147."""
    code, out, err = _cli(capsys, "study", "--case", "xv15-short-period", "--samples-list", "17",
                          "--particles-list", "4", "--generations", "1", "--repeats", "1", "--json", "--quiet",
                          "--out", str(tmp_path / "study"))
    assert code == 0, err
    study = json.loads(out)
    code, out, err = _cli(capsys, "optimize", "xv15-short-period", "--seed", "0", "--generations", "1",
                          "--particles", "20", "--width", "rule", "--polish", "0", "--random-draws", "2",
                          "--json", "--quiet", "--no-figures", "--out", str(tmp_path / "run"))
    assert code == 0, err
    assert study["width"] == "rule" and study["fixed_particles"] == 20
    # the same seed stream and problem (to 1e-12: the two code paths may round the last digit apart)
    assert study["samples"][0]["final_mean"] == pytest.approx(json.loads(out)["optimized"]["mse"], rel=1e-12)


def test_a_figure_name_matplotlib_cannot_write_is_refused_before_the_work(tmp_path, capsys):
    """From outside (session 10): validate computed the whole table, then failed on
    --png v.txt (the table lost); field wrote its CSV first. Refused up front now."""
    from tilt_model import cli as model_cli

    assert model_cli.main(["validate", "--png", str(tmp_path / "v.txt")]) == 2
    assert "'.txt' is not an image format matplotlib writes" in capsys.readouterr().err
    csv = tmp_path / "g.csv"
    assert model_cli.main(["field", "--nx", "3", "--ny", "3", "--csv", str(csv), "--png", str(tmp_path / "g.xyz")]) == 2
    assert "'.xyz' is not an image format" in capsys.readouterr().err and not csv.exists()
    code, _, err = _cli(capsys, "bag", "compare", "bags/none.mcap", "bags/none.mcap", "--png", str(tmp_path / "c.csv"))
    assert code == 2 and "'.csv' is not an image format" in err


def test_bag_info_does_not_invent_optimizer_settings_for_a_simulation_record():
    """From outside (session 10): bag info of a `tiltrotor simulate` record printed
    method dpsork / width rule / polish 0 (the defaults of old optimizer records), which
    that simulation never had."""
    from tilt_optimizer.app.bag_cli import _config_view

    sim = _config_view({"case": {"name": "xv15-short-period"}, "seed": 1, "simulation": "short-period"})
    assert sim["simulation"] == "short-period" and sim["method"] is sim["width"] is sim["polish"] is None
    old = _config_view({"case": {"name": "peaks20"}, "seed": 1, "particles": 20})  # an optimizer record, v1
    assert (old["method"], old["width"], old["polish"]) == ("dpsork", "rule", 0) and "simulation" not in old


def test_bag_replay_refuses_a_recorded_truth_that_is_not_finite(tmp_path, capsys, monkeypatch):
    """From outside (session 10): replay printed MSE nan and exited 0 for a record whose
    validation truth holds NaN."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_cli_defects import _craft

    src = Path(__file__).resolve().parent.parent / "bags" / "peaks20_seed1_g20.mcap"

    def nan_truth(topic, msg):
        if topic == "/validation_grid":
            out = list(msg["outputs"])
            out[5] = float("nan")
            msg["outputs"] = out
        return msg

    bad = _craft(src, tmp_path / "nan.mcap", nan_truth)
    code, _, err = _cli(capsys, "bag", "replay", str(bad))
    assert code == 2 and "validation truth holds 1 non-finite value(s)" in err, err
    assert _cli(capsys, "bag", "replay", str(src))[0] == 0
    # through the node: refused before the node starts (it started one, then refused)
    import tilt_surrogate.client as client

    def no_node(*args, **kwargs):
        raise AssertionError("a surrogate node was started for a record that cannot be replayed")

    monkeypatch.setattr(client, "surrogate_predictor", no_node)
    code, _, err = _cli(capsys, "bag", "replay", str(bad), "--via-node")
    assert code == 2 and "validation truth holds 1 non-finite value(s)" in err, err


def test_a_method_study_refuses_a_case_named_twice(capsys):
    """From outside (session 10): `study --methods dpsork,pso --seeds 2 peaks20 peaks20` ran
    the case once while its progress counted to 8 and stopped at [4/8]."""
    code, _, err = _cli(capsys, "study", "--methods", "dpsork,pso", "--seeds", "2", "peaks20", "peaks20")
    assert code == 2 and "named more than once: peaks20" in err, err


def test_a_function_plant_of_several_outputs_runs_and_study_takes_bounds(tmp_path, monkeypatch, capsys):
    """From outside (session 10): a module:function returning Y[N, 2] was refused ("expected
    (961, 1)") though the suite's own wording accepts Y[N, k]; and `study` told the user to
    give --bounds, which it did not have."""
    (tmp_path / "s10multi.py").write_text(
        "import numpy as np\n\ndef two(X):\n    return np.stack([X[:, 0] ** 2, np.sin(X[:, 1])], axis=1)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    small = ["--bounds", "0,1;-2,2", "--generations", "3", "--quiet"]
    code, out, err = _cli(capsys, "optimize", "s10multi:two", *small, "--samples", "10", "--particles", "4",
                          "--random-draws", "2", "--no-figures", "--json", "--out", str(tmp_path / "run"))
    assert code == 0, err
    net = json.loads((tmp_path / "run" / "network.json").read_text())
    assert [o["name"] for o in net["outputs"]] == ["y0", "y1"]
    code, out, err = _cli(capsys, "study", "--methods", "dpsork,pso", "--seeds", "2", "s10multi:two", *small,
                          "--json")
    assert code == 0, err
    assert [r["method"] for r in json.loads(out)["cases"][0]["rows"]] == ["dpsork", "pso"]
    code, _, err = _cli(capsys, "study", "--methods", "dpsork", "--seeds", "1", "peaks20", "--bounds", "0,1")
    assert code == 2 and "no case here is one" in err


def test_the_parameter_study_refuses_bounds_it_would_ignore(capsys):
    code, _, err = _cli(capsys, "study", "--case", "peaks20", "--bounds", "0,1;0,1")
    assert code == 2 and "parameter study runs a registered --case" in err


# ----------------------------------------------------------------- from outside, session 11
def test_a_figure_is_reported_under_the_name_it_is_written_as(tmp_path, capsys):
    """From outside (session 11): `--png fld` wrote fld.png but reported "fld"; `bag compare
    --png ''` wrote a hidden .png (field and validate take '' for no figure) and `--png
    FOLDER` wrote FOLDER.png (field and validate refuse it); `field --csv a.png --png a.png`
    lost the CSV under the figure."""
    from tilt_model import cli as model_cli

    bag = str(Path(__file__).resolve().parent.parent / "bags" / "peaks20_seed1_g20.mcap")
    code, out, err = _cli(capsys, "bag", "compare", bag, bag, "--png", str(tmp_path / "cmp"), "--json")
    assert code == 0, err
    assert json.loads(out)["png"] == str(tmp_path / "cmp.png") and (tmp_path / "cmp.png").stat().st_size > 0
    for bad, why in ((str(tmp_path), "it is a folder"), (str(tmp_path / "nodir" / "c.png"), "does not exist")):
        code, _, err = _cli(capsys, "bag", "compare", bag, bag, "--png", bad)
        assert code == 2 and why in err, (bad, err)
    code, out, err = _cli(capsys, "bag", "compare", bag, bag, "--png", "", "--json")  # '' is none, as for field
    assert code == 0 and json.loads(out)["png"] is None and not list(Path.cwd().glob(".png")), err
    assert model_cli.main(["field", "--nx", "3", "--ny", "3", "--csv", str(tmp_path / "f.csv"),
                           "--png", str(tmp_path / "fld")]) == 0
    assert json.loads(capsys.readouterr().out)["png"] == str(tmp_path / "fld.png")
    assert (tmp_path / "fld.png").stat().st_size > 0 and not (tmp_path / "fld").exists()
    same = str(tmp_path / "a.png")
    assert model_cli.main(["field", "--nx", "3", "--ny", "3", "--csv", same, "--png", same]) == 2
    assert "name the same file" in capsys.readouterr().err and not Path(same).exists()


def test_bag_info_into_a_closed_pipe_stops_quietly(tmp_path, monkeypatch, capsys):
    """From outside (session 11): `tiltrotor bag info X | head -1` printed "error: [Errno 32]
    Broken pipe" and exited 2; the bag tools' own error guard caught it before cli.main."""
    import io
    import sys

    from tilt_optimizer.app.cli import main

    sink = open(tmp_path / "sink", "w")

    class ClosedPipe(io.StringIO):
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            return sink.fileno()

    bag = str(Path(__file__).resolve().parent.parent / "bags" / "peaks20_seed1_g20.mcap")
    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    try:
        assert main(["bag", "info", bag]) == 141
    finally:
        sink.close()
    assert "Broken pipe" not in capsys.readouterr().err


@pytest.mark.parametrize("command", [["optimize", "peaks20", "--out"], ["study", "peaks20", "--out"],
                                     ["launch", "peaks20", "--out"], ["simulate", "short-period", "--out"],
                                     ["fly", "scenario.yaml", "--out"], ["optimize", "peaks20", "--resume"],
                                     ["simulate", "short-period", "--run"]])
def test_an_empty_out_folder_is_refused(command, tmp_path, capsys, monkeypatch):
    """From outside (session 11): `optimize peaks20 --out ''` wrote into the default runs/
    folder, as if --out were not given."""
    from tilt_optimizer.app.cli import main

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:  # an argparse error
        main([*command, ""])
    err = capsys.readouterr().err
    assert e.value.code == 2 and f"{command[-1]} needs a folder name, got an empty one" in err, err
    assert not (tmp_path / "runs").exists()


def test_a_constant_field_has_no_ratio_to_its_baselines(tmp_path, monkeypatch, capsys):
    """From outside (session 11): a constant plant's run printed "random mean / optimized =
    infx" (0/0 is no ratio; report.json held null)."""
    from tilt_optimizer.core.baselines import mse_ratio

    assert mse_ratio(2.0, 0.5) == 4.0 and mse_ratio(1.0, 0.0) == float("inf")
    for nan in ((0.0, 0.0), (1.0, float("nan")), (float("nan"), 1.0)):
        assert mse_ratio(*nan) != mse_ratio(*nan), nan  # NaN: no ratio
    (tmp_path / "s11plants.py").write_text("import numpy as np\n\ndef const(X):\n    return np.zeros(len(X))\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    code, out, err = _cli(capsys, "optimize", "s11plants:const", "--bounds", "0,1;-2,2", "--samples", "6",
                          *SMALL[:-1], "--no-figures", "--out", str(tmp_path / "run"))
    assert code == 0, err
    assert "random mean / optimized = n/a on the grid" in out and "infx" not in out, out
    report = json.loads((tmp_path / "run" / "report.json").read_text())
    assert report["ratio_random_mean_to_optimized"] is None


def test_the_optimizer_comparison_refuses_the_parameter_studys_options(capsys):
    """From outside (session 11): `study --methods dpsork vanderpol --case peaks20 --repeats 2`
    ran vanderpol and ignored --case and --repeats without a word."""
    code, _, err = _cli(capsys, "study", "--methods", "dpsork", "vanderpol", "--case", "peaks20")
    assert code == 2 and "both name the comparison's cases" in err, err
    code, _, err = _cli(capsys, "study", "--methods", "dpsork", "vanderpol", "--repeats", "2", "--samples-list", "10")
    assert code == 2 and "--samples-list, --repeats are the parameter study's" in err, err
    code, _, err = _cli(capsys, "study", "vanderpol", "--particles-list", "10")
    assert code == 2 and "--particles-list is the parameter study's" in err, err


def test_resume_refuses_force_as_it_refuses_other_settings(tmp_path, capsys):
    """From outside (session 11): `optimize --resume DIR --force` was taken and --force
    ignored, where --seed, --out, ... are refused with "drop --X"."""
    code, _, err = _cli(capsys, "optimize", "peaks20", "--resume", str(tmp_path), "--force")
    assert code == 2 and "drop --force" in err, err
