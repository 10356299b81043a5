"""XV-15 trim (level flight) over hover and the paper's conversion corridor, and the
stability/control derivatives at those trims.  Physics checks, not snapshots.

The sweeps share module-scoped fixtures (one continuation sweep per nacelle angle).
"""
import numpy as np
import pytest

from tilt_model.xv15 import XV15Plant, rotor_thrust_breakdown, trim, trim_sweep
from tilt_model.xv15 import params as P
from plant_fd import central_difference

IDX = {n: i for i, n in enumerate(XV15Plant().input_names)}
OUT = {n: i for i, n in enumerate(XV15Plant().output_names)}
# every 5 m/s inside the paper's ranges, plus the ends (section 4)
SPEEDS_30 = [37.9, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 79.6]
SPEEDS_70 = [64.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0]


@pytest.fixture(scope="module")
def plant():
    return XV15Plant()


@pytest.fixture(scope="module")
def hover():
    return trim(0.0, 0.0)


@pytest.fixture(scope="module")
def sweep30():
    return trim_sweep(30.0, SPEEDS_30)


@pytest.fixture(scope="module")
def sweep70():
    return trim_sweep(70.0, SPEEDS_70)


def test_hover_trim(hover):
    assert hover.converged, hover.message
    assert hover.residual < 1e-6
    b = rotor_thrust_breakdown(hover.inputs[None])
    W = P.MASS_KG * P.G_MPS2
    T = b["thrust_total_N"][0]
    download = b["airframe_force_N"][0, 2]  # wing in the rotor wake (+z = down)
    theta = hover.attitude["theta_rad"]
    # vertical balance: rotor thrust = weight + the airframe download, within 0.5 %
    assert abs(T * np.cos(theta) - (W + download)) / W < 0.005
    # the download is the few-to-ten percent of a real tiltrotor, so thrust/weight is too
    assert 0.03 < download / W < 0.15
    assert 1.0 < T / W < 1.15
    assert 0.08 < b["CT_over_sigma"][0] < 0.15
    lo, hi = P.DELTA_COL_RANGE_DEG
    assert lo < hover.controls["delta_col"] < hi
    # symmetric trim: no lateral controls, wings level
    for n in ("delta_dcol", "delta_lat", "delta_dlon"):
        assert abs(hover.controls[n]) < 1e-6
    assert abs(hover.attitude["phi_rad"]) < 1e-12


def test_hover_thrust_equals_weight_without_the_wing_in_the_wake(monkeypatch):
    # the same trim with the rotor-wake/wing interaction switched off: nothing else
    # carries weight at zero airspeed, so the total rotor thrust is the weight (0.5 %)
    monkeypatch.setattr(P, "WAKE_WING_FRACTION", 0.0)
    res = trim(0.0, 0.0)
    assert res.converged and res.residual < 1e-6
    b = rotor_thrust_breakdown(res.inputs[None])
    W = P.MASS_KG * P.G_MPS2
    assert abs(b["thrust_total_N"][0] - W) / W < 0.005
    assert abs(b["airframe_force_N"][0, 2]) / W < 1e-3
    assert 0.08 < b["CT_over_sigma"][0] < 0.15
    lo, hi = P.DELTA_COL_RANGE_DEG
    assert lo < res.controls["delta_col"] < hi


def test_trim_json_fields(hover):
    d = hover.to_dict()
    for k in ("converged", "residual", "controls", "attitude", "state", "inputs", "message"):
        assert k in d
    assert len(d["inputs"]) == 18


@pytest.mark.parametrize("which", ["sweep30", "sweep70"])
def test_corridor_trims_converge(which, request):
    for r in request.getfixturevalue(which):
        assert r.converged, r.message
        assert r.residual < 1e-6
        # trimmed accelerations really are zero when the plant is asked directly
        y = XV15Plant().evaluate(r.inputs[None])[0]
        assert np.max(np.abs(y[[0, 1, 2, 6, 7, 8]])) < 1e-6
        for name, v in r.controls.items():
            var = XV15Plant.inputs[IDX[name]]
            assert var.lower <= v <= var.upper


def test_no_trim_is_reported_clearly():
    r = trim(130.0, 0.0)  # helicopter mode cannot fly level at 130 m/s
    assert not r.converged
    assert "no trim" in r.message and r.residual > 1e-6




def _derivative(plant, x, name, h, out="q_dot"):
    d1 = central_difference(plant, x, name, h)[OUT[out]]
    d2 = central_difference(plant, x, name, h / 2)[OUT[out]]
    # well-defined finite difference: h and h/2 agree
    assert d2 == pytest.approx(d1, rel=2e-3, abs=1e-7), (name, d1, d2)
    return d2


def test_pitch_damping_at_corridor_trims(plant, sweep30, sweep70, hover):
    for r in [hover] + sweep30 + sweep70:
        assert _derivative(plant, r.inputs, "q", 1e-3) < 0, r.airspeed_mps


def test_cyclic_control_power_at_30deg(plant, sweep30):
    # documented sign: positive delta_lon tilts the discs forward -> nose-down q-dot
    for r in sweep30:
        assert _derivative(plant, r.inputs, "delta_lon", 0.01) < 0, r.airspeed_mps


def test_elevator_authority_grows_with_dynamic_pressure_at_70deg(plant, sweep70):
    d = np.array([_derivative(plant, r.inputs, "delta_ele", 0.01) for r in sweep70])
    assert np.all(d < 0)  # trailing edge down -> nose down
    assert np.all(np.diff(np.abs(d)) > 0)
    qbar = 0.5 * P.RHO_KGM3 * np.array(SPEEDS_70) ** 2
    ratio = np.abs(d) / qbar  # roughly proportional to dynamic pressure
    assert ratio.max() / ratio.min() < 1.3


# --- command line (tilt_model.cli) -------------------------------------------------------
def test_cli_trim_json(capsys):
    import json

    from tilt_model.cli import main
    assert main(["trim", "--nacelle-deg", "30", "--airspeed-mps", "60", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("converged", "residual", "controls", "attitude", "state"):
        assert k in d
    assert d["converged"] and d["residual"] < 1e-6


@pytest.mark.parametrize("argv, words", [
    (["trim", "--nacelle-deg", "95", "--airspeed-mps", "60"], "--nacelle-deg must be within 0..90"),
    (["trim", "--nacelle-deg", "30"], "needs --airspeed-mps"),
    (["trim", "--airspeed-mps", "60"], "needs --nacelle-deg"),
    (["field", "--x", "nonsense"], "nonsense"),
    (["field", "--output", "z_dot"], "z_dot"),
])
def test_cli_bad_arguments_exit_2(argv, words, capsys):
    from tilt_model.cli import main
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and "error" in err[-1] and words in err[-1]


def test_cli_field_writes_csv_and_png(tmp_path, capsys):
    from tilt_model.cli import main
    csv, png = tmp_path / "f.csv", tmp_path / "f.png"
    assert main(["field", "--nx", "4", "--ny", "3", "--csv", str(csv), "--png", str(png)]) == 0
    rows = csv.read_text().strip().splitlines()
    assert rows[0] == "airspeed,delta_lon,q_dot,ok" and len(rows) == 13
    assert png.stat().st_size > 1000
