"""The XV-15 as flown: pilot controls and mixer, flapping stop, rpm schedule and
governor, flaps, and the validation table (issue 11).  Physics checks, not snapshots."""
import json
import math

import numpy as np
import pytest

from tilt_model import cli as model_cli
from tilt_model.xv15 import XV15Plant, evaluate_full, trim, trim_sweep
from tilt_model.xv15 import controls as C
from tilt_model.xv15 import pilot as PT
from tilt_model.xv15 import params as P
from tilt_model.xv15.airframe import wing_lift_curve
from tilt_model.xv15.slices import SLICES, Xv15Slice, make_slice
from tilt_model.xv15.trim import PAPER_CORRIDOR, paper_corridor_sweep

PILOT = XV15Plant(inputs="pilot")
PI = {n: i for i, n in enumerate(PILOT.input_names)}


def pilot_point(**kw):
    x = np.zeros(len(PILOT.inputs))
    x[PI["power_lever_in"]] = 5.0
    x[PI["gov_col_deg"]] = 4.0
    x[PI["rpm"]] = 565.0
    for k, v in kw.items():
        x[PI[k]] = v
    return x


def test_pilot_level_names_and_errors():
    assert PILOT.input_names[9:] == list(C.PILOT_CONTROL_NAMES)
    assert XV15Plant().input_dim == 18  # the actuator level stays the default
    with pytest.raises(ValueError, match="inputs must be"):
        XV15Plant(inputs="cockpit")
    with pytest.raises(ValueError, match="actuator level only"):
        XV15Plant(workers=2, inputs="pilot")
    with pytest.raises(Exception, match="stick_lon_in"):
        PILOT.evaluate(pilot_point(stick_lon_in=6.0)[None])


def test_rotor_control_authority_is_phased_out_at_nacelle_90():
    """At zero airspeed (no elevator/rudder/flaperon power) the stick and pedals act
    through the rotors only: full in helicopter mode, (near) zero at nacelle 90."""
    def auth(nac, name, out):
        X = np.vstack([pilot_point(delta_IS=nac, **{name: s}) for s in (1.0, -1.0)])
        y = PILOT.evaluate(X)
        return abs(y[0, out] - y[1, out]) / 2.0

    for name, out, keep in (("stick_lon_in", 1, 0.0), ("pedal_in", 2, 0.0), ("stick_lat_in", 0, C.DCOL_AIRPLANE)):
        a0, a90 = auth(0.0, name, out), auth(90.0, name, out)
        assert a0 > 0.02, (name, a0)
        assert a90 <= max(keep, 1e-3) * 1.5 * a0, (name, a0, a90)
    # the mixer itself: rotor cyclic / differential cyclic / power-lever collective are zero at 90
    Xa, _ = C.pilot_to_actuator(np.vstack([pilot_point(delta_IS=90.0, stick_lon_in=4.8, pedal_in=2.5,
                                                       gov_col_deg=0.0)]))
    assert abs(Xa[0, 12]) < 1e-12 and abs(Xa[0, 13]) < 1e-12 and abs(Xa[0, 9]) < 1e-12
    assert Xa[0, 15] == pytest.approx(C.ELE_MAX_DEG) and Xa[0, 16] == pytest.approx(20.0)


def test_flapping_never_passes_the_stop_and_the_stop_is_reported():
    rng = np.random.default_rng(3)
    plant = XV15Plant()
    b = plant.bounds
    X = b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((600, 18))
    _, ok, d = evaluate_full(X)
    flap = np.maximum(d["flapping_R_rad"], d["flapping_L_rad"])
    assert np.nanmax(flap) <= P.FLAP_STOP_RAD * (1 + 1e-12)
    at = d["at_flap_stop"]
    assert 0.02 < at.mean() < 0.98
    free = np.hypot(d["rotor"]["beta_free"][:, 0], d["rotor"]["beta_free"][:, 1])
    lim = np.hypot(d["rotor"]["beta"][:, 0], d["rotor"]["beta"][:, 1])
    M = X.shape[0]
    on = d["rotor"]["at_stop"]
    # on the stop exactly where the free solution is past it; below it, the free solution
    fin = np.isfinite(free)
    assert np.array_equal(on[fin], free[fin] > P.FLAP_STOP_RAD)
    assert np.allclose(lim[fin & ~on], free[fin & ~on], rtol=0, atol=1e-15)
    assert np.allclose(lim[on], P.FLAP_STOP_RAD, rtol=1e-12)
    assert np.array_equal(at, on[:M] | on[M:])
    # the stop's moment is the free solution's imbalance, zero off the stop
    sm = d["rotor"]["stop_moment"]
    assert np.all(sm[fin & ~on] == 0.0) and np.all(np.hypot(*sm[on].T) > 0)
    # pitch rates that put the discs on the stop still give finite, converged answers
    t = trim(60.0, 30.0).inputs
    Xs = np.tile(t, (4, 1))
    Xs[:, 1] = [1.5, 2.0, 2.5, 3.0]
    y, ok2, dd = evaluate_full(Xs)
    assert ok2.all() and dd["at_flap_stop"][1:].all() and np.all(np.isfinite(y))


def test_governor_holds_the_selected_rpm_across_a_trim_sweep():
    """Quasi-steady governor: the rotors turn at the selected rpm at every trim (the rotor
    speed recovered from the thrust and C_T), the collective takes up the torque."""
    for nac, rpm, speeds in ((90.0, 458.0, [100.0, 110.0, 120.0, 130.0]), (30.0, 565.0, [45.0, 60.0, 75.0])):
        sw = trim_sweep(nac, speeds, rpm=rpm)
        assert all(r.converged for r in sw)
        cols = [r.controls["delta_col"] for r in sw]
        assert np.all(np.diff(cols) > 0)  # more collective for the torque of a faster flight
        for r in sw:
            _, _, d = evaluate_full(r.inputs[None], rpm=r.diagnostics["rpm"], flap_deg=r.diagnostics["flap_deg"])
            T, CT = d["thrust_R_N"][0], d["rotor"]["C_T"][0]
            omega = math.sqrt(T / (CT * P.RHO_KGM3 * math.pi * P.RADIUS_M**4))
            assert abs(omega * 30 / math.pi / rpm - 1.0) < P.RPM_GOVERNOR_TOL
    # 458 rpm needs more collective than 565 rpm for the same airplane-mode trim
    a, b = trim(110.0, 90.0, rpm=458.0), trim(110.0, 90.0, rpm=565.0)
    assert a.converged and b.converged and a.controls["delta_col"] > b.controls["delta_col"] + 2.0


def test_configuration_schedule_and_bad_settings():
    from tilt_model.xv15.model import configuration_schedule
    rpm, flap = configuration_schedule(np.array([0.0, 30.0, 70.0, 80.0, 90.0]))
    assert np.allclose(rpm[:4], 565.0) and rpm[4] == pytest.approx(458.0)
    assert np.allclose(flap[:4], 40.0) and flap[4] == pytest.approx(0.0)
    with pytest.raises(ValueError, match="rpm"):
        trim(60.0, 30.0, rpm=100.0)
    with pytest.raises(ValueError, match="flap"):
        trim(60.0, 30.0, flap_deg=-5.0)


@pytest.fixture(scope="module")
def validate_cli(tmp_path_factory):
    """One ``tiltrotor validate --json --quick --png`` for the module (about 1.5 min):
    (exit code, the JSON, the PNG path)."""
    import contextlib
    import io

    png = tmp_path_factory.mktemp("validate") / "v.png"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = model_cli.main(["validate", "--json", "--quiet", "--quick", "--png", str(png)])
    return rc, json.loads(out.getvalue()), png


def test_flaps_raise_lift_and_lower_the_corridor_low_speed_limit(validate_cli):
    _, _, clmax0, a0 = wing_lift_curve(0.0)
    _, _, clmax40, a40 = wing_lift_curve(40.0)
    assert 1.2 < clmax0 < 1.5 and 10.0 < a0 < 13.0  # NACA 64-series-like wing
    assert clmax40 > clmax0 + 0.3 and a40 < a0
    # the low-speed limits of the validation table (validation.low_speed_limit at nacelle
    # 30 / 70 / 90, refined to 0.25 m/s), flaps 40/25 against flaps 0
    rows = {r["condition"]: r["model"] for r in validate_cli[1]["rows"]
            if r["quantity"] == "conversion corridor low-speed limit, m/s"}
    v40, v0 = rows["mast 60 / 20 / 0 deg, flaps 40/25"], rows["mast 60 / 20 / 0 deg, flaps 0"]
    for nac, lo40, lo0 in zip((30.0, 70.0, 90.0), v40, v0):
        assert lo40 < lo0 - 2.0, (nac, lo0, lo40)


@pytest.fixture(scope="module")
def pilot_corridor():
    out = [PT.trim_pilot(0.0, 0.0)]
    for nac, (lo, hi) in PAPER_CORRIDOR.items():
        speeds = sorted({lo, hi, *np.arange(math.ceil(lo / 5.0) * 5.0, hi, 5.0)})
        out += [PT.trim_pilot(float(v), nac) for v in speeds]
    return out


def test_hover_and_corridor_trim_at_both_levels(pilot_corridor):
    act = paper_corridor_sweep()
    for r in act:
        assert r.converged and r.residual < 1e-6, r.message
        assert r.diagnostics["flapping_deg"] <= 12.0 and not r.diagnostics["at_flap_stop"]
    for r in pilot_corridor:
        assert r.converged and r.residual < 1e-6, r.message
        assert r.diagnostics["flapping_deg"] <= 12.0 and not r.diagnostics["at_flap_stop"]
        assert -C.STICK_LON_IN < r.pilot["stick_lon_in"] < C.STICK_LON_IN
    # the pilot-level trim is a trim of the pilot-level plant
    y = PILOT.evaluate(np.vstack([r.inputs for r in pilot_corridor]))
    assert np.max(np.abs(y[:, [0, 1, 2, 6, 7, 8]])) < 1e-6


def test_lateral_programme_reduces_lateral_flapping():
    r = trim(50.0, 30.0)
    X = np.vstack([r.inputs, r.inputs])
    cfg = {"rpm": r.diagnostics["rpm"], "flap_deg": r.diagnostics["flap_deg"]}
    _, _, d = evaluate_full(X, lat_prog_deg=np.array([0.0, float(C.lateral_programme(30.0, 50.0))]), **cfg)
    lat = np.abs(d["rotor"]["beta"][:2, 1])
    assert lat[1] < 0.3 * lat[0]


def test_governed_early_field_is_monotonic_in_cyclic():
    """The nacelle-30 q-dot field with the governor (engine torque of the 60 m/s trim)
    falls with forward cyclic at every airspeed of 37.9-79.6 m/s; the held-collective
    slice (the paper's case) folds at high forward cyclic, where the rotor unloads."""
    sweep, outputs, v_ref, nac, hold = SLICES["xv15-early"]
    gov = Xv15Slice("g", sweep, list(outputs), trim_airspeed_mps=v_ref, nacelle_deg=nac, governor=True)
    held = make_slice("xv15-early")
    L = np.linspace(-15.0, 15.0, 31)
    folds = 0
    for V in np.linspace(37.9, 79.6, 6):
        x = np.column_stack([np.full(L.size, V), L])
        assert np.all(np.diff(gov.evaluate(x)[:, 0]) < 0), V
        folds += int(np.any(np.diff(held.evaluate(x)[:, 0]) > 0))
    assert folds >= 3


def test_cli_validate_json_and_png(validate_cli):
    rc, res, png = validate_cli
    assert rc == 0
    rows = res["rows"]
    assert len(rows) == 16 and png.stat().st_size > 10_000
    for r in rows:
        assert {"quantity", "condition", "published", "model", "ratio", "within_15pct"} <= set(r)
        assert math.isfinite(r["ratio"]) and r["ratio"] > 0
        assert r["within_15pct"] == all(abs(x - 1) <= 0.15 for x in r["ratios"])
        if not isinstance(r["published"], list):
            assert r["ratio"] == pytest.approx(r["model"] / r["published"], rel=1e-3)
    assert res["summary"]["within_15pct"] == sum(r["within_15pct"] for r in rows)
    # the supplementary check is reported beside the table, never counted in it
    sup = res["supplementary"]
    assert [r["source"] for r in sup] == ["TM X-62407 Table 8.3.2"] and "damping of 0.33 1/s" in sup[0]["note"]
    assert all(r["basis"].startswith(("prediction (1975", "flight test", "report figure")) for r in rows)
    assert sup[0]["ratio"] == pytest.approx(sup[0]["model"] / 9.0, rel=1e-3)
    assert res["summary"]["rows"] == 16
    by = {(r["quantity"], r["condition"]): r for r in rows}
    # the rows the model is built to reproduce: hover power and control power, airplane mode
    for key in (("hover power, kW at the rotors", "SL, 565 rpm, 13,000 lb"),
                ("hover pitch control power, rad/s^2 (full fore-aft stick)", "SCAS off, +-4.8 in"),
                ("pitch control power per inch, airplane mode, rad/s^2/in", "458 rpm, flaps up, 194 / 253 kt"),
                ("power required, airplane mode, kW", "458 rpm, 207 kt")):
        assert by[key]["within_15pct"], by[key]


def test_hover_attitude_response_is_the_first_order_response_of_its_derivatives():
    """The flown 1-second attitude response (validation.attitude_response_deg_per_in)
    against the first-order response built from the model's own pitch damping and stick
    sensitivity at the same hover trim: within 3 % (the speed coupling is small in 1 s),
    below the undamped response, and forward stick pitches the nose down."""
    from tilt_model.xv15 import validation as V

    hv = PT.trim_pilot(0.0, 0.0)
    assert hv.converged
    damping = -V._derivative(hv, "q", "q_dot", 0.01)
    sens = abs(V._derivative(hv, "stick_lon_in", "q_dot", 0.05))
    flown, fwd, aft = V.attitude_response_deg_per_in(hv, details=True)
    assert fwd < 0.0 < aft and flown == pytest.approx(0.5 * (aft - fwd))  # forward stick: nose down
    assert flown == pytest.approx(V.first_order_attitude_deg(sens, damping), rel=0.03)
    assert flown < math.degrees(sens / 2.0)  # undamped: sens t^2 / 2
    # the first-order helper against a numerical solution of q' = S - M q, theta' = q
    from scipy.integrate import solve_ivp

    for S, M in ((0.35, 0.85), (0.30, 1.54), (0.5, 1e-6), (0.2, 4.0)):
        sol = solve_ivp(lambda t, y: [S - M * y[0], y[0]], (0.0, 1.0), [0.0, 0.0], rtol=1e-11, atol=1e-13)
        assert V.first_order_attitude_deg(S, M) == pytest.approx(math.degrees(sol.y[1, -1]), rel=1e-7)
    assert V.first_order_attitude_deg(0.35, V.damping_for_attitude(0.35, 9.0)) == pytest.approx(9.0)
    X = np.vstack([hv.inputs, hv.inputs])
    X[0, PI["stick_lon_in"]] += 1.0
    X[1, PI["stick_lon_in"]] -= 1.0
    qd = PILOT.evaluate_batch(X, check_bounds=False).outputs[:, 1]
    assert qd[0] < 0 < qd[1]


def test_corridor_limits_on_processes_are_the_limits_of_one():
    from tilt_model.xv15 import validation as V

    jobs = [(30.0, 40.0), (30.0, 0.0)]
    coarse = {"v_lo": 25.0, "v_hi": 65.0, "step": 10.0, "refine_mps": 2.5}
    here = V._CorridorLimits(1, jobs, **coarse).get()
    assert all(math.isfinite(v) for v in here) and here[0] < here[1]  # flaps lower it
    assert V._CorridorLimits(2, jobs, **coarse).get() == here  # same numbers, same order
    # an error in a worker names its job; close() stops the pool at once
    bad = V._CorridorLimits(2, [(30.0, 40.0), (95.0, 0.0)], **coarse)
    with pytest.raises(RuntimeError, match="nacelle 95 deg, flaps 0 failed in a worker"):
        bad.get()
    bad.close()
    assert bad.pool is None


@pytest.mark.parametrize("bad", ["0", "two", "65"])
def test_cli_validate_bad_workers_exits_2(bad, capsys):
    with pytest.raises(SystemExit) as exc:
        model_cli.main(["validate", "--workers", bad])
    assert exc.value.code == 2
    assert "--workers" in capsys.readouterr().err


def test_cli_validate_bad_png_folder_exits_2(tmp_path, capsys):
    rc = model_cli.main(["validate", "--png", str(tmp_path / "nope" / "v.png")])
    assert rc == 2
    assert "does not exist" in capsys.readouterr().err


def test_lateral_programme_table_is_the_models():
    """The stored programme is what fit_lateral_programme gives with this model (where
    the speed trims): a change of the model must refit it."""
    # a spread of the table's nodes (refitting all 84 takes minutes: bench-sized, not a test)
    rows, cols = [1, 3, 6], [2, 5, 8]
    fit = PT.fit_lateral_programme(C.PROG_NACELLE_DEG[rows], C.PROG_AIRSPEED_MPS[cols])
    stored = C.PROG_LAT_DEG[np.ix_(rows, cols)]
    ok = np.isfinite(fit)
    assert ok.sum() >= 4
    assert np.max(np.abs(fit[ok] - stored[ok])) < 0.01


def test_pilot_level_slice_is_held_at_a_pilot_trim():
    from tilt_model.plant import PlantError
    s = Xv15Slice("p", {"airspeed": (37.9, 79.6), "stick_lon_in": (-4.8, 4.8)}, ["q_dot"],
                  trim_airspeed_mps=60.0, nacelle_deg=30.0, level="pilot")
    stick = s.template[s.base.input_names.index("stick_lon_in")]
    assert abs(s.evaluate(np.array([[60.0, stick]]))[0, 0]) < 1e-6
    y = s.evaluate(np.array([[60.0, stick - 0.5], [60.0, stick + 0.5]]))[:, 0]
    assert y[0] > 0 > y[1]  # aft stick pitches up, forward down
    with pytest.raises(PlantError, match="level"):
        Xv15Slice("p", {"stick_lon_in": (-1, 1)}, ["q_dot"], trim_airspeed_mps=60.0, nacelle_deg=30.0, level="x")
