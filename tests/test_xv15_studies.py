"""The paper's tiltrotor studies (issue 4): the XV-15 cases, the short-period response, NDI."""
import json

import numpy as np
import pytest

from tilt_optimizer.experiments.cases import get_case
from tilt_optimizer.app.cli import main
from runs import run as run_case
from tilt_optimizer.experiments.short_period import square_wave


def test_xv15_early_meets_the_issue(tmp_path):
    r = run_case("xv15-early", seed=1, out_dir=tmp_path / "early", record=False, figures=False)
    opt, b = r["optimized"], r["baselines"]
    assert r["samples"] == 9 and r["particles"] == 20 and r["generations"] == 200
    assert opt["mse"] * 20 <= b["random"]["mse_mean"]
    assert opt["mse"] < b["lhs"]["mse"] and opt["mse"] < b["sobol"]["mse"]
    assert opt["test_mse"] <= 3 * opt["mse"] and opt["mse"] <= 3 * opt["test_mse"]
    # issue 10's bars, met since the final polish (session 9): MSE <= 1e-4, random median >= 30x
    assert opt["mse"] <= 1e-4 and b["random"]["mse_median"] >= 30 * opt["mse"]
    assert r["polish"]["generations"] == 200 and r["polish"]["mse"] <= r["polish"]["start_mse"]
    # one model batch per generation, the swarm's and the polish's, and one per reported
    # network (the swarm's best is scored too where the polish improved on it)
    assert r["plant_calls"] == 2 + 200 + r["polish"]["generations"] + (2 if r["polish"]["improved"] else 1)


def test_xv15_late_meets_the_issue():
    r = run_case("xv15-late", seed=1, write=False)
    opt, b = r["optimized"], r["baselines"]
    assert opt["mse"] * 10 <= b["random"]["mse_mean"]
    assert opt["mse"] < b["random"]["mse_median"] and opt["mse"] < b["lhs"]["mse"] and opt["mse"] < b["sobol"]["mse"]
    assert opt["test_mse"] <= 3 * opt["mse"] and opt["test_mse"] < b["random"]["test_mse_median"]


@pytest.mark.parametrize("name", ["xv15-early", "xv15-early-elevator", "xv15-late", "xv15-late-cyclic",
                                  "xv15-short-period"])
def test_case_definitions_hold_the_rest_at_trim(name):
    case = get_case(name)
    plant = case.plant()
    held = plant.describe()["held_at"]
    for zero in ("p", "r", "phi", "psi", "v", "delta_dcol", "delta_lat", "delta_dlon", "delta_ail", "delta_rud"):
        assert held[zero] == pytest.approx(0.0, abs=1e-9), zero
    assert held["delta_IS"] == (30.0 if "early" in name or "short" in name else 70.0)
    # the field is finite on the whole validation grid (every point converged)
    lo, hi = plant.bounds[:, 0], plant.bounds[:, 1]
    corners = np.array(np.meshgrid(*[[a, b] for a, b in zip(lo, hi)], indexing="ij")).reshape(len(lo), -1).T
    assert np.all(np.isfinite(plant.evaluate(corners)))


def test_square_wave_is_bipolar_from_two_seconds():
    t = np.array([0.0, 1.99, 2.0, 3.9, 4.0, 5.9, 6.0, 9.99, 10.0])
    np.testing.assert_array_equal(square_wave(t), [0, 0, 3, 3, -3, -3, 3, -3, 0])


@pytest.fixture(scope="module")
def short_period_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sp") / "run"
    assert main(["simulate", "short-period", "--seed", "1", "--out", str(out), "--quiet", "--json"]) == 0
    return out


def test_short_period_meets_the_issue(short_period_run):
    res = json.loads((short_period_run / "short_period.json").read_text())
    rms = res["rms_error"]
    assert rms["optimized"]["q"] < 0.5 * rms["random"]["q"]
    assert {"w", "q"} <= set(rms["optimized"]) and {"w", "q"} <= set(rms["random"])
    rows = (short_period_run / "short_period.csv").read_text().splitlines()
    assert len(rows) == 1 + 1201  # 12 s at 0.01 s
    assert (short_period_run / "short_period.png").stat().st_size > 0
    report = json.loads((short_period_run / "report.json").read_text())
    assert report["samples"] == 17 and report["network"]["n_neurons"] <= 16
    # bag info shows the simulation record's results (session 11: it showed none)
    from tilt_optimizer.app.bag_cli import info

    shown = info(short_period_run / "short_period.mcap")["results"]
    assert shown["rms_error"] == rms and shown["optimized_mse"] == report["optimized"]["mse"]


def test_ndi_meets_the_issue(short_period_run, capsys):
    assert main(["simulate", "ndi", "--run", str(short_period_run), "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    rms = out["rms_tracking_error"]
    assert rms["network"] <= 1.1 * rms["true_inverse"] + 0.01
    assert rms["network"] < rms["random_network"]
    assert (short_period_run / "ndi.png").stat().st_size > 0


def test_simulate_refuses_a_run_of_another_case(tmp_path, capsys):
    run = tmp_path / "peaks"
    run_case("peaks20", seed=0, generations=3, random_draws=2, out_dir=run, record=False, figures=False)
    assert main(["simulate", "ndi", "--run", str(run), "--quiet"]) == 2
    assert "not of 'xv15-short-period'" in capsys.readouterr().err
