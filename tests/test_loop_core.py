"""The in-loop cores: XV-15 simulator, scenario files, incremental NDI, `tiltrotor fly`."""
import json
import math

import numpy as np
import pytest
import yaml

from tilt_model.sim import NACELLE_RATE_DPS, XV15Sim, airspeed_mps
from tilt_model.xv15 import evaluate_full, trim
from tilt_surrogate import ndi
from tilt_surrogate.scenario import load_scenario, scenario_from_dict

SHORT = {
    "name": "short", "rate_hz": 50, "height_m": 200,
    "waypoints": [[0, 45, 20], [3, 48, 24]],
    "doublets": [{"axis": "q", "start_s": 0.4, "period_s": 1.0, "amplitude_radps": 0.06},
                 {"axis": "p", "start_s": 1.6, "period_s": 1.0, "amplitude_radps": 0.08}],
    "corridor": {0: [0, 60], 30: [0, 130], 90: [70, 130]},
}


@pytest.fixture(scope="module")
def trim60():
    t = trim(60.0, 30.0)
    assert t.converged
    return t


@pytest.fixture(scope="module")
def short_setup():
    sc = scenario_from_dict(SHORT)
    g = ndi.Guidance(sc)
    trims = ndi.corridor_trims([(45.0, 20.0), (48.0, 24.0), (40.0, 15.0), (55.0, 30.0)])
    net = ndi.train_loop_network(trims, n_samples=240, max_neurons=100, seed=1)
    rnd = ndi.train_loop_network(trims, n_samples=240, max_neurons=100, seed=1, pattern="random")
    return sc, g, net, rnd


# -------------------------------------------------------------------------- simulator
@pytest.mark.parametrize("integrator", ["rk4", "rk4-loads-held"])
def test_trim_is_an_equilibrium_of_the_simulator(trim60, integrator):
    sim = XV15Sim(0.01, integrator=integrator)
    sim.reset_trim(trim60, height_m=100.0)
    u = trim60.inputs[9:17]
    for _ in range(50):
        out = sim.step(u[None], 30.0)
    s = out.state[0]
    assert np.all(np.abs(s[:3]) < 1e-4)  # rates stay ~0
    assert abs(s[4] - trim60.inputs[4]) < 1e-4
    assert abs(s[11] - 100.0) < 0.01  # level flight
    assert s[9] == pytest.approx(0.5 * airspeed_mps(trim60.inputs[:9][None])[0] * math.cos(0.0), rel=1e-3)
    assert not out.saturated.any() and out.model_ok.all()


def test_loads_held_integrator_stays_close_to_full_rk4(trim60):
    """An elevator pulse: the pitch rate with loads held over each 5 ms step follows full RK4."""
    q = {}
    for integ in ("rk4", "rk4-loads-held"):
        sim = XV15Sim(0.005, integrator=integ)
        sim.reset_trim(trim60)
        hist = []
        for k in range(80):
            u = trim60.inputs[9:17].copy()
            if k < 30:
                u[6] += 3.0
            hist.append(sim.step(u[None], 30.0).state[0, 1])
        q[integ] = np.array(hist)
    peak = np.max(np.abs(q["rk4"]))
    assert peak > 0.01  # the pulse moved the aircraft
    assert np.max(np.abs(q["rk4"] - q["rk4-loads-held"])) < 0.05 * peak


def test_warm_started_inflow_gives_the_cold_solution_in_fewer_passes(trim60):
    """The simulator starts each step's rotor inflow from the last step's: the same
    solution to the solver's tolerance (loads and a whole flight), fewer blade-element passes."""
    X = np.asarray(trim60.inputs, dtype=float)[None].repeat(3, axis=0)
    X[1, 12] += 2.0  # longitudinal cyclic
    X[2, 6] += 3.0  # u
    cold, ok, det = evaluate_full(X)
    assert ok.all()
    lam = det["rotor"]["lambda"]
    warm, ok_w, det_w = evaluate_full(X, inflow_guess=lam + 1e-4)
    assert ok_w.all()
    assert np.allclose(warm, cold, rtol=1e-5, atol=1e-6)  # the inflow tolerance is 1e-8
    assert np.max(np.abs(det_w["rotor"]["lambda"] - lam)) < 1e-7
    assert det_w["rotor"]["iterations"].max() < det["rotor"]["iterations"].max()
    with pytest.raises(ValueError, match=r"inflow_guess must be \(6, 3\)"):
        evaluate_full(X, inflow_guess=np.zeros((3, 3)))
    bad = lam.copy()
    bad[0] = np.nan  # a row without a usable guess gets the cold start
    assert np.allclose(evaluate_full(X, inflow_guess=bad)[0], cold, rtol=1e-5, atol=1e-6)

    states = {}
    for warm_start in (True, False):
        sim = XV15Sim(0.005)
        sim.reset_trim(trim60)
        for k in range(200):
            u = trim60.inputs[9:17].copy()
            u[3] += 1.5 * math.sin(k / 20.0)
            sim.step(u[None], 30.0 + 0.05 * k)
            if not warm_start:
                sim._inflow = None  # every step from the linear-aerodynamics start
        states[warm_start] = sim.state.copy()
    # rates, attitudes, velocities to 1e-8; positions (integrated twice) to 1e-7
    assert np.allclose(states[True][:, :9], states[False][:, :9], rtol=1e-8, atol=1e-8)
    assert np.allclose(states[True][:, 9:], states[False][:, 9:], rtol=1e-8, atol=1e-7)
    assert np.max(np.abs(states[True][0, :3])) > 1e-3  # the cyclic moved the aircraft


def test_nacelle_rate_limit_and_saturation(trim60):
    sim = XV15Sim(0.01)
    sim.reset_trim(trim60)
    u = trim60.inputs[9:17].copy()
    u[3] = 40.0  # longitudinal cyclic beyond its +-15 deg
    out = sim.step(u[None], 90.0)
    assert out.surfaces[0, 3] == 15.0 and out.saturated[0, 3] and out.saturated[0].sum() == 1
    assert out.state[0, 12] == pytest.approx(30.0 + NACELLE_RATE_DPS * 0.01)
    for _ in range(9):
        out = sim.step(trim60.inputs[9:17][None], 90.0)
    assert out.state[0, 12] == pytest.approx(30.0 + NACELLE_RATE_DPS * 0.1)


def test_simulator_refuses_bad_input(trim60):
    with pytest.raises(ValueError, match="dt_s"):
        XV15Sim(1.0)
    with pytest.raises(ValueError, match="unknown integrator"):
        XV15Sim(0.01, integrator="euler")
    sim = XV15Sim(0.01)
    with pytest.raises(RuntimeError, match="reset"):
        sim.step(np.zeros((1, 8)), 0.0)
    sim.reset_trim(trim60)
    with pytest.raises(ValueError, match=r"surfaces_deg must be \(1, 8\)"):
        sim.step(np.zeros((1, 7)), 0.0)
    with pytest.raises(ValueError, match="finite"):
        sim.step(np.full((1, 8), np.nan), 0.0)


# -------------------------------------------------------------------------- scenarios
def test_conversion_scenario_loads_and_its_schedule_stays_in_its_corridor():
    from tilt_optimizer.app.fly import scenario_path

    sc = load_scenario(scenario_path("conversion"))
    assert sc.waypoints[:, 2].max() == 90.0 and sc.waypoints[0, 2] == 0.0 and sc.waypoints[-1, 2] == 0.0
    t = np.linspace(0, sc.t_end_s, 2000)
    lo, hi = sc.corridor_limits(sc.nacelle_cmd(t))
    V = sc.airspeed_cmd(t)
    assert np.all(V >= lo + 5.0) and np.all(V <= hi)
    assert {d.axis for d in sc.doublets} == {"p", "q"}


@pytest.mark.parametrize("change, message", [
    ({"colour": 1}, "unknown scenario keys"),
    ({"waypoints": [[0, 20, 0], [0, 30, 0]]}, "increase"),
    ({"waypoints": [[0, 20, 0], [5, 30, 95]]}, "nacelle_deg = 95"),
    ({"rate_hz": 1000, "waypoints": [[0, 20, 0], [3000, 20, 0]]}, "steps"),
    ({"corridor": {0: [50, 40], 90: [70, 130]}}, "min < max"),
    ({"doublets": [{"axis": "x", "start_s": 0, "period_s": 1, "amplitude_radps": 0.1}]}, "axis must be"),
    ({"rate_hz": "fast"}, "rate_hz must be a number"),
])
def test_scenario_errors_name_the_field(change, message):
    with pytest.raises(ValueError, match=message):
        scenario_from_dict(dict(SHORT, **change))


def test_scenario_file_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_scenario(bad)
    with pytest.raises(ValueError, match="does not exist"):
        load_scenario(tmp_path / "none.yaml")
    obj = tmp_path / "obj.yaml"
    obj.write_text("!!python/object/apply:os.system ['true']\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_scenario(obj)


# -------------------------------------------------------------------------- controller
def test_mixer_reproduces_every_trim(trim60):
    s, col = ndi.unmix_trim(trim60.inputs)
    np.testing.assert_allclose(ndi.mix(s[None], col, 30.0)[0], trim60.inputs[9:17], atol=1e-9)


def test_network_inverse_reaches_the_increment(short_setup):
    sc, g, net, _ = short_setup
    inv = ndi.NetworkInverse(net)
    x = g.initial_state()
    s0, col = g.initial_controls()
    delta = np.array([0.05, -0.1, 0.02])
    s1, conv = inv.increment(x, s0, col, delta)
    assert conv
    V = float(airspeed_mps(x[None])[0])
    f = net.predict(np.array([[V, x[12], *s0], [V, x[12], *s1]]))
    np.testing.assert_allclose(f[1] - f[0], delta, atol=1e-7)
    # the next increment starts from the last answer's output, without a second network call
    s2, conv = inv.increment(x, s1, col, -delta)
    np.testing.assert_allclose(net.predict(np.array([[V, x[12], *s2]]))[0], f[0], atol=1e-7)


def test_true_inverse_reaches_the_increment_on_the_model(short_setup):
    sc, g, _, _ = short_setup
    x = g.initial_state()
    s0, col = g.initial_controls()
    delta = np.array([0.02, -0.03, 0.01])
    s1, conv = ndi.TrueInverse().increment(x, s0, col, delta)
    assert conv
    X = np.zeros((2, 18))
    X[:, :9] = x[:9]
    X[:, 9:17] = ndi.mix(np.vstack([s0, s1]), col, x[12])
    X[:, 17] = x[12]
    xd = evaluate_full(X)[0]
    np.testing.assert_allclose(xd[1, :3] - xd[0, :3], delta, atol=2e-3)  # one Newton step


def test_loop_network_refuses_a_foreign_network(trim60):
    from tilt_surrogate.rbf import RBFNetwork

    X = np.random.default_rng(0).uniform(size=(20, 2))
    net = RBFNetwork(spread=0.5).fit(X, X[:, 0], input_names=["airspeed", "delta_lon"], output_names=["q_dot"])
    with pytest.raises(ValueError, match="loop network must map"):
        ndi.NetworkInverse(net)


def test_short_flight_tracks_commands_and_is_reproducible(short_setup):
    sc, g, net, rnd = short_setup
    res = {lab: ndi.run_loop(g, inv) for lab, inv in
           (("network", ndi.NetworkInverse(net)), ("true", ndi.TrueInverse()),
            ("random", ndi.NetworkInverse(rnd)))}
    rms = {k: r.rms_tracking_error() for k, r in res.items()}
    for k, r in res.items():
        assert r.completed_steps == sc.n_steps == 150, k
    for a in "pqr":
        assert rms["network"][a] <= 1.2 * rms["true"][a] + 0.01
    # the doublets were flown: the pitch rate follows +0.06 then -0.06 rad/s
    q = res["true"].states[:, 1]
    t = res["true"].t_s
    # the doublet's two halves, each over 40 % of the 0.06 rad/s command (issue 11's flaps 40/25
    # lowered the response at this condition from 0.031 to 0.028 rad/s)
    assert q[(t > 0.7) & (t < 0.9)].mean() > 0.025 and q[(t > 1.2) & (t < 1.4)].mean() < -0.025
    # one step of command delay (the pipelined loop) still tracks
    late = ndi.run_loop(g, ndi.NetworkInverse(net), delay_steps=1).rms_tracking_error()
    for a in "pqr":
        assert late[a] <= 1.5 * rms["network"][a] + 0.005
    # exactly reproducible: the same network file gives the same flight
    again = ndi.run_loop(g, ndi.NetworkInverse(net))
    np.testing.assert_array_equal(again.states, res["network"].states)
    # same seed, same network
    trims = ndi.corridor_trims([(45.0, 20.0), (48.0, 24.0), (40.0, 15.0), (55.0, 30.0)])
    net2 = ndi.train_loop_network(trims, n_samples=240, max_neurons=100, seed=1)
    assert net2.to_dict() == net.to_dict()


# -------------------------------------------------------------------------- tiltrotor fly
def test_fly_command_writes_report_record_and_figures(tmp_path, short_setup, capsys):
    from tilt_optimizer.app import fly

    _, _, net, rnd = short_setup
    scen = tmp_path / "short.yaml"
    scen.write_text(yaml.safe_dump(SHORT))
    net.save(tmp_path / "n.json")
    rnd.save(tmp_path / "r.json")
    out = tmp_path / "out"
    rc = fly.main([str(scen), "--controller", "network", "--json", "--out", str(out), "--quiet",
                   "--network", str(tmp_path / "n.json"), "--random-network", str(tmp_path / "r.json")])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["steps"] == 150 and rep["deadline_misses"] >= 0
    assert set(rep["rms_tracking_error"]) == {"network", "true_inverse", "random_network"}
    for lab in rep["rms_tracking_error"].values():
        assert set(lab) == {"p", "q", "r"} and all(v >= 0 for v in lab.values())
    assert all(rep["network_within_bound"].values())
    for f in ("record.mcap", "report.json", "timehistory_network.png", "timehistory_true_inverse.png"):
        assert (out / f).stat().st_size > 0
    from mcap.reader import make_reader

    with open(out / "record.mcap", "rb") as fh:
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    assert "/fly/network/state" in topics and "/fly/random_network/command" in topics
    # the suite's record reader takes it (run config first, report last)
    from tilt_msgs_py.record import read_run

    rec = read_run(out / "record.mcap")
    assert rec.complete and not rec.warnings
    # an occupied folder is refused, exit 2, one line
    rc = fly.main([str(scen), "--out", str(out), "--quiet", "--only"])
    err = capsys.readouterr().err
    assert rc == 2 and "already holds files" in err and err.count("\n") == 1


def test_fly_refuses_unknown_scenario_and_bad_rate(capsys, tmp_path):
    from tilt_optimizer.app import fly

    assert fly.main(["nowhere", "--out", str(tmp_path / "o")]) == 2
    assert "unknown scenario 'nowhere'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        fly.main(["conversion", "--rate", "-5"])
    assert e.value.code == 2


def test_realtime_core_loop_is_paced_by_the_wall_clock(short_setup):
    sc, g, net, _ = short_setup
    res = ndi.run_loop(g, ndi.NetworkInverse(net), realtime=True)
    assert res.completed_steps == sc.n_steps
    assert res.wall_s >= 0.95 * sc.t_end_s  # never ahead of the clock
    assert 0 <= res.deadline_misses <= sc.n_steps
