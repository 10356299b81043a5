"""XV-15 plant (paper section 2.1): interface, input checks, vectorization, symmetry, signs.

Physics checks, not snapshots.  Run: PYTHONPATH=src/tilt_model python -m pytest tests/test_xv15_model.py
"""
import numpy as np
import pytest

from tilt_model import get_plant, plant_names
from tilt_model.plant import PlantError, PlantEvaluationError
from tilt_model.xv15 import XV15Plant, evaluate_full, rotor_thrust_breakdown
from tilt_model.xv15 import eom
from tilt_model.xv15 import params as P
from plant_fd import central_difference

INPUTS = ["p", "q", "r", "phi", "theta", "psi", "u", "v", "w", "delta_col", "delta_dcol",
          "delta_lat", "delta_lon", "delta_dlon", "delta_ail", "delta_ele", "delta_rud", "delta_IS"]
OUTPUTS = ["p_dot", "q_dot", "r_dot", "phi_dot", "theta_dot", "psi_dot", "u_dot", "v_dot", "w_dot"]
IDX = {n: i for i, n in enumerate(INPUTS)}


@pytest.fixture(scope="module")
def plant():
    return XV15Plant()


def point(**kw):
    x = np.zeros(18)
    x[IDX["delta_col"]] = 12.0
    for k, v in kw.items():
        x[IDX[k]] = v
    return x


def random_points(plant, n, seed=0):
    rng = np.random.default_rng(seed)
    b = plant.bounds
    return b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((n, b.shape[0]))


# --- interface (eq. 14) ---------------------------------------------------------------
def test_names_and_registry(plant):
    assert plant.input_names == INPUTS
    assert plant.output_names == OUTPUTS
    assert "xv15" in plant_names()
    assert isinstance(get_plant("xv15"), XV15Plant)
    from tilt_model.xv15 import register  # noqa: F401  (the module the registry imports)
    v = plant.inputs[IDX["delta_IS"]]
    assert (v.lower, v.upper, v.unit) == (0.0, 90.0, "deg")
    assert plant.inputs[IDX["delta_lon"]].lower == -15.0  # paper's cyclic range
    assert all(v.bounded for v in plant.inputs)


@pytest.mark.parametrize("bad, words", [
    (np.zeros((3, 17)), "shape"),
    (np.full((2, 18), np.nan), "NaN"),
])
def test_bad_shape_and_nan(plant, bad, words):
    with pytest.raises(PlantError, match=words):
        plant.evaluate(bad)


@pytest.mark.parametrize("nac", [-1.0, 95.0])
def test_nacelle_outside_range(plant, nac):
    with pytest.raises(PlantError, match="delta_IS"):
        plant.evaluate(point(delta_IS=nac)[None])


def test_vectorized_equals_per_point_loop(plant):
    X = random_points(plant, 300, seed=1)
    X[:100, 0:3] *= 0.1  # a share of gentle states as well
    batch = plant.evaluate_batch(X)
    loop = [plant.evaluate_batch(X[i:i + 1]) for i in range(X.shape[0])]
    ok = np.array([r.ok[0] for r in loop])
    Y = np.vstack([r.outputs for r in loop])
    assert np.array_equal(ok, batch.ok)
    assert ok.mean() > 0.9
    assert np.max(np.abs(Y[ok] - batch.outputs[ok])) <= 1e-12


def test_a_points_answer_does_not_depend_on_its_batch(plant, monkeypatch):
    # bit for bit: reordered, cut into uneven blade-element blocks, or alone -- what makes
    # XV15Plant(workers=n) and split ROS batches give the same numbers as one process
    from tilt_model.xv15 import rotor

    X = random_points(plant, 240, seed=5)
    X[:120, 0:3] *= 0.1
    ref = plant.evaluate_batch(X)
    perm = np.random.default_rng(3).permutation(X.shape[0])
    shuffled = plant.evaluate_batch(X[perm])
    np.testing.assert_array_equal(shuffled.outputs, ref.outputs[perm])
    np.testing.assert_array_equal(shuffled.ok, ref.ok[perm])
    for block in (37, 3):  # many blocks of 36-37 rotors; the smallest allowed, of 2-3
        monkeypatch.setattr(rotor, "BET_BLOCK", block)
        blocked = plant.evaluate_batch(X[5:203])
        np.testing.assert_array_equal(blocked.outputs, ref.outputs[5:203])
    monkeypatch.undo()
    for i in (0, 7, 150, 239):
        np.testing.assert_array_equal(plant.evaluate_batch(X[i:i + 1]).outputs[0], ref.outputs[i])


def test_unconverged_points_are_reported(plant):
    # deep vortex-ring state: hovering rotor descending at 12 m/s along its axis
    # (hover induced velocity is ~14 m/s): the quasi-steady inflow has no solution
    X = np.vstack([point(w=12.0, delta_col=12.0), point(delta_col=12.0)])
    res = plant.evaluate_batch(X)
    assert res.ok.tolist() == [False, True]
    assert np.all(np.isnan(res.outputs[0])) and np.all(np.isfinite(res.outputs[1]))
    assert "converge" in res.messages[0]
    with pytest.raises(PlantEvaluationError):
        plant.evaluate(X)


# --- symmetry and counter-rotation ---------------------------------------------------
@pytest.mark.parametrize("nac, u, w, q, col, lon, ele", [
    (0.0, 0.0, 0.0, 0.0, 14.0, 0.0, 0.0),
    (30.0, 60.0, 7.0, 0.3, 10.0, 3.0, 2.0),
    (70.0, 80.0, 5.0, -0.5, 25.0, -4.0, -8.0),
    (90.0, 120.0, 2.0, 0.0, 40.0, 0.0, 0.0),
])
def test_symmetric_inputs_give_no_lateral_motion(plant, nac, u, w, q, col, lon, ele):
    x = point(delta_IS=nac, u=u, w=w, q=q, delta_col=col, delta_lon=lon, delta_ele=ele, theta=0.05)
    y = plant.evaluate(x[None])[0]
    scale = max(1.0, np.max(np.abs(y)))
    for name in ("p_dot", "r_dot", "v_dot", "phi_dot", "psi_dot"):
        assert abs(y[OUTPUTS.index(name)]) < 1e-10 * scale, name
    # the two rotors carry the same thrust and opposite torques
    b = rotor_thrust_breakdown(x[None])
    assert b["thrust_right_N"][0] == pytest.approx(b["thrust_left_N"][0], rel=1e-12)
    assert b["torque_right_Nm"][0] == pytest.approx(b["torque_left_Nm"][0], rel=1e-12)


def test_mirror_lateral_inputs_mirror_lateral_outputs(plant):
    x = point(delta_IS=30.0, u=50.0, w=5.0, v=3.0, p=0.2, r=-0.1, delta_lat=2.0, delta_dcol=1.0,
              delta_dlon=1.5, delta_ail=3.0, delta_rud=2.0, phi=0.1)
    xm = x.copy()
    for n in ("v", "p", "r", "phi", "delta_lat", "delta_dcol", "delta_dlon", "delta_ail", "delta_rud"):
        xm[IDX[n]] = -xm[IDX[n]]
    y, ym = plant.evaluate(np.vstack([x, xm]))
    for n in ("q_dot", "u_dot", "w_dot", "theta_dot"):
        assert ym[OUTPUTS.index(n)] == pytest.approx(y[OUTPUTS.index(n)], rel=1e-9, abs=1e-10)
    for n in ("p_dot", "r_dot", "v_dot", "phi_dot", "psi_dot"):
        assert ym[OUTPUTS.index(n)] == pytest.approx(-y[OUTPUTS.index(n)], rel=1e-9, abs=1e-10)


# --- control signs (documented in docs/xv15-model.md) ---------------------------------
def test_helicopter_mode_control_signs(plant):
    base = point(delta_col=14.7)
    d = central_difference(plant, base, "delta_lon", 1.0)  # discs forward: nose down, accelerate
    assert d[OUTPUTS.index("q_dot")] < 0 and d[OUTPUTS.index("u_dot")] > 0
    d = central_difference(plant, base, "delta_lat", 1.0)  # discs right: side force right
    assert d[OUTPUTS.index("v_dot")] > 0
    d = central_difference(plant, base, "delta_dcol", 1.0)  # left rotor up: roll right
    assert d[OUTPUTS.index("p_dot")] > 0
    d = central_difference(plant, base, "delta_dlon", 1.0)  # left disc forward, right aft: nose right
    assert d[OUTPUTS.index("r_dot")] > 0
    d = central_difference(plant, base, "delta_col", 1.0)  # more collective: climb (w up)
    assert d[OUTPUTS.index("w_dot")] < 0


def test_airplane_mode_surface_signs(plant):
    base = point(delta_IS=90.0, u=110.0, w=3.0, delta_col=40.0, theta=0.03)
    d = central_difference(plant, base, "delta_ele", 1.0)  # trailing edge down: nose down
    assert d[OUTPUTS.index("q_dot")] < 0
    d = central_difference(plant, base, "delta_ail", 1.0)
    assert d[OUTPUTS.index("p_dot")] > 0
    d = central_difference(plant, base, "delta_rud", 1.0)
    assert d[OUTPUTS.index("r_dot")] > 0
    d = central_difference(plant, base, "v", 1.0)  # weathercock stability
    assert d[OUTPUTS.index("r_dot")] > 0
    d = central_difference(plant, base, "p", 0.05)  # roll damping
    assert d[OUTPUTS.index("p_dot")] < 0


# --- equations of motion (eq. 13) ------------------------------------------------------
def test_eom_gravity_inertia_and_kinematics():
    n = 3
    s = np.zeros((n, 9))
    s[1, 3], s[1, 4] = 0.3, 0.2  # phi, theta
    s[2, 0:3] = [0.4, 0.2, -0.3]
    s[2, 3:5] = [0.1, -0.2]
    F = np.zeros((n, 3))
    M = np.zeros((n, 3))
    M[2] = [1000.0, -2000.0, 500.0]
    nac = np.zeros(n)
    xd = eom.state_derivative(s, F, M, nac)
    g = P.G_MPS2
    assert xd[0, 8] == pytest.approx(g)  # free fall, level
    assert xd[1, 6] == pytest.approx(-g * np.sin(0.2))
    assert xd[1, 7] == pytest.approx(g * np.cos(0.2) * np.sin(0.3))
    assert xd[1, 8] == pytest.approx(g * np.cos(0.2) * np.cos(0.3))
    # moment equations with Ixz hold when x-dot is put back in
    p, q, r = s[2, 0:3]
    pd, qd, rd = xd[2, 0:3]
    Ix, Iy, Iz, Ixz = (v[2] for v in eom.inertia(nac))
    assert pd * Ix - Ixz * (p * q + rd) + q * r * (Iz - Iy) == pytest.approx(1000.0)
    assert qd * Iy + r * p * (Ix - Iz) + (p * p - r * r) * Ixz == pytest.approx(-2000.0)
    assert rd * Iz - Ixz * (pd - q * r) + p * q * (Iy - Ix) == pytest.approx(500.0)
    phi, th = 0.1, -0.2
    assert xd[2, 3] == pytest.approx(p + np.tan(th) * (q * np.sin(phi) + r * np.cos(phi)))
    assert xd[2, 4] == pytest.approx(q * np.cos(phi) - r * np.sin(phi))
    assert xd[2, 5] == pytest.approx((q * np.sin(phi) + r * np.cos(phi)) / np.cos(th))


def test_rotor_sanity_hover():
    b = rotor_thrust_breakdown(point(delta_col=14.7)[None])
    assert P.OMEGA_RADPS * P.RADIUS_M == pytest.approx(225.4, abs=0.5)
    # thrust of the right order for W/2 = 28.9 kN, blade loading normal
    assert 25e3 < b["thrust_right_N"][0] < 35e3
    assert 0.08 < b["CT_over_sigma"][0] < 0.15
    # momentum theory: lambda0 = sqrt(C_T/2) within the tip-loss / non-uniformity margin
    lam0 = b["lambda_right"][0, 0]
    assert lam0 == pytest.approx(np.sqrt(b["C_T_right"][0] / 2), rel=0.02)
    # figure of merit of a real rotor
    T = b["thrust_total_N"][0] / 2
    P_ideal = T * np.sqrt(T / (2 * P.RHO_KGM3 * np.pi * P.RADIUS_M**2))
    fm = P_ideal / (b["power_total_W"][0] / 2)
    assert 0.6 < fm < 0.85
    assert b["inflow_iterations"][0] <= P.INFLOW_MAX_ITER


def test_inflow_converges_tightly(plant):
    X = random_points(plant, 200, seed=3)
    _, ok, d = evaluate_full(X)
    it = d["rotor"]["iterations"]
    conv = d["rotor"]["converged"]
    assert conv.mean() > 0.9
    assert np.all(it[conv] <= P.INFLOW_MAX_ITER)
    assert ok.sum() == (conv[:200] & conv[200:]).sum()


def test_inflow_newton_jacobians_match_finite_differences(plant, monkeypatch):
    # the Newton iteration of eq. (4) uses analytic derivatives: of the blade-element
    # loads [C_T, C_Ls, C_Mc] with respect to the inflow (flapping included) and of the
    # Pitt-Peters matrix with respect to lambda0; both against central differences
    from tilt_model.xv15 import rotor

    X = random_points(plant, 60, seed=8)
    X[:30, 0:3] *= 0.1
    captured = {}
    real = rotor._blocked_pass

    def spy(st_, lam, beta, Bl, *args, **kwargs):
        if Bl is not None and "args" not in captured:
            captured["args"] = (st_, lam.copy(), beta.copy(), Bl.copy())
        return real(st_, lam, beta, Bl, *args, **kwargs)

    monkeypatch.setattr(rotor, "_blocked_pass", spy)
    plant.evaluate_batch(X)
    monkeypatch.undo()
    st, lam, beta, Bl = captured["args"]
    beta_base = beta - np.einsum("mij,mj->mi", Bl, lam)

    def loads(la):
        out = rotor.blade_element_pass(st, la, beta_base + np.einsum("mij,mj->mi", Bl, la))
        return np.stack([out["C_T"], out["C_Ls"], out["C_Mc"]], axis=1)

    dC = rotor.blade_element_pass(st, lam, beta, Bl=Bl)["dC"]
    h = 1e-7
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd = (loads(lam + e) - loads(lam - e)) / (2 * h)
        scale = np.abs(fd).max(axis=1, keepdims=True) + 1e-12
        assert np.max(np.abs(fd - dC[:, :, j]) / scale) < 1e-6
    geo = rotor._wind_geometry(st["mu_x"], st["mu_y"])
    L, dL = rotor._pitt_peters(geo, st["mu_z"], lam[:, 0], derivative=True)
    fd = (rotor._pitt_peters(geo, st["mu_z"], lam[:, 0] + h)
          - rotor._pitt_peters(geo, st["mu_z"], lam[:, 0] - h)) / (2 * h)
    scale = np.abs(fd).max(axis=(0, 1)) + 1e-12
    assert np.max(np.abs(fd - dL) / scale) < 1e-5
