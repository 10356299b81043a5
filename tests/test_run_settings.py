"""Typed run settings and result, the one case resolver, and the shape of run_case."""
import inspect
import json

import pytest

from tilt_msgs_py.record import read_run
from tilt_optimizer.app.cli import main
from tilt_optimizer.experiments.cases import CaseError, case_for_record, resolve_case
from tilt_optimizer.run.runner import run_case
from tilt_optimizer.run.settings import RunOutput, RunResult, RunSettings, SettingsError


def test_run_case_takes_a_handful_of_parameters():
    assert len(inspect.signature(run_case).parameters) <= 6


def test_settings_round_trip_through_the_record(tmp_path):
    s = RunSettings.resolve("peaks20", seed=4, particles=5, generations=3, random_draws=2, baselines=False)
    assert (s.samples, s.particles, s.generations, s.rk4_step) == (40, 5, 3, 2.0)
    assert RunSettings.from_dict(s.to_dict()) == s
    result = run_case(s, RunOutput(folder=tmp_path / "r", figures=False))
    assert isinstance(result, RunResult) and "baselines" not in result.to_dict()
    cfg = read_run(tmp_path / "r" / "run.mcap").config
    assert {k: cfg[k] for k in s.to_dict()} == json.loads(json.dumps(s.to_dict()))  # the settings part
    assert RunSettings.from_dict(cfg) == s  # resume = settings from the record
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["optimized"]["mse"] == result.mse and report["optimized"]["pattern"] == result.to_dict()[
        "optimized"]["pattern"]


def test_bad_settings_are_refused_before_any_folder(tmp_path):
    with pytest.raises(SettingsError, match="at least 1"):
        RunSettings.resolve("peaks20", particles=0)
    with pytest.raises(SettingsError, match="RK4 step"):
        RunSettings.resolve("peaks20", step=0.0)
    s = RunSettings.resolve("peaks20", samples=2)
    with pytest.raises(SettingsError, match="too few for 2 inputs"):
        run_case(s, RunOutput(folder=tmp_path / "x"))
    assert not (tmp_path / "x").exists()


def test_one_resolver_with_its_own_error(tmp_path, monkeypatch, capsys):
    assert resolve_case("peaks20").name == "peaks20"
    with pytest.raises(CaseError, match="unknown case 'nope'"):
        resolve_case("nope")
    with pytest.raises(CaseError, match="--bounds is for a plant given as module:function"):
        resolve_case("peaks20", bounds="0,1")
    with pytest.raises(CaseError, match="lower >= upper"):
        resolve_case("math:hypot", bounds="1,0;0,1")
    (tmp_path / "bowl_mod.py").write_text("def bowl(X):\n    return (X**2).sum(axis=1)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    c = resolve_case("bowl_mod:bowl", bounds="-1,1;-2,2", grid=5, samples=7)
    assert c.n_samples == 7 and c.grid_shape == (5, 5) and c.spec["bounds"] == [[-1.0, 1.0], [-2.0, 2.0]]
    cfg = RunSettings.resolve(c, seed=1).to_dict()
    assert case_for_record(cfg, "bowl_mod:bowl").spec == c.spec
    with pytest.raises(CaseError, match="naming that plant"):
        case_for_record(cfg, "peaks20")
    # the CLI goes through the same resolver: one line, exit 2
    assert main(["optimize", "nope", "--quiet"]) == 2
    from tilt_optimizer.experiments.cases import case_names

    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"known cases are {case_names()}" in err


def test_the_output_options_are_runoutputs_fields_and_no_setting():
    """The optimizer node and the launcher split a run's options by OUTPUT_OPTIONS (one list;
    each held its own copy): every one is a RunOutput field, none a RunSettings one."""
    import dataclasses

    from tilt_optimizer.run.settings import OUTPUT_OPTIONS, RunOutput, RunSettings

    assert set(OUTPUT_OPTIONS) <= {f.name for f in dataclasses.fields(RunOutput)}
    assert not set(OUTPUT_OPTIONS) & {f.name for f in dataclasses.fields(RunSettings)}
