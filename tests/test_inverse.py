"""Inverse model: Newton on the analytic Jacobian, bounded fallback, saturation."""
import numpy as np
import pytest

import inverse_baseline_loader  # the solver before the fast path, for comparison

from tilt_surrogate.inverse import solve_inverse
from tilt_surrogate.rbf import RBFNetwork


@pytest.fixture(scope="module")
def net():
    # q_dot = -2 q + 0.3 u - 0.01 u^2 style field over (q, u), smooth and monotone in u
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(-1, 1, 60), rng.uniform(-15, 15, 60)])
    y = -2 * X[:, 0] + 0.3 * X[:, 1] - 0.004 * X[:, 1] ** 2
    return RBFNetwork(spread=0.3).fit(X, y, bounds=[[-1, 1], [-15, 15]], input_names=["q", "delta_lon"],
                                      output_names=["q_dot"])


def test_inverse_reaches_the_wanted_output_in_batch(net):
    q = np.linspace(-0.8, 0.8, 9)[:, None]
    wanted = np.full((9, 1), 0.5)
    res = solve_inverse(net, q, wanted, state_names=["q"], wanted_names=["q_dot"])
    assert res.converged.all()
    full = np.column_stack([q[:, 0], res.controls[:, 0]])
    np.testing.assert_allclose(net.predict(full), wanted, atol=1e-8)
    assert not res.saturated.any()
    assert res.free_inputs == ["delta_lon"]


def test_unreachable_output_saturates(net):
    res = solve_inverse(net, [[0.0]], [[50.0]], state_names=["q"])
    assert not res.converged[0]
    assert res.saturated[0, 0] and res.controls[0, 0] == pytest.approx(15.0)


def test_bad_names_and_shapes(net):
    with pytest.raises(ValueError, match="unknown state input"):
        solve_inverse(net, [[0.0]], [[0.0]], state_names=["p"])
    with pytest.raises(ValueError, match="wanted must have shape"):
        solve_inverse(net, [[0.0]], [[0.0, 1.0]], state_names=["q"])


# -- fast path, vectorized path, bounded work (issue 12 item 4, issue 13 item 19) ----------


@pytest.fixture(scope="module")
def net3():
    """Three outputs (p_dot, q_dot, r_dot-like) over two held and three free inputs."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (300, 5))
    A = np.array([[1.0, 0.2, -0.1], [0.1, -0.8, 0.2], [-0.2, 0.1, 0.9]])
    Y = X[:, 2:] @ A.T + 0.3 * X[:, [0]] - 0.2 * X[:, [1]] ** 2 + 0.1 * X[:, 2:] ** 2
    return RBFNetwork(spread=0.6, max_neurons=120).fit(
        X, Y, bounds=[[-1, 1]] * 5, input_names=["V", "nac", "a", "b", "c"], output_names=["pd", "qd", "rd"])


def test_fast_path_equals_vectorized_path_square_system(net3):
    rng = np.random.default_rng(4)
    for _ in range(20):
        s = rng.uniform(-0.8, 0.8, (1, 2))
        want = net3.predict(np.column_stack([s, rng.uniform(-0.5, 0.5, (1, 3))]))
        fast = solve_inverse(net3, s, want, state_names=["V", "nac"])
        vec = solve_inverse(net3, s, want, state_names=["V", "nac"], method="vectorized")
        assert fast.converged[0] and vec.converged[0]
        np.testing.assert_allclose(fast.controls, vec.controls, atol=1e-9)
        np.testing.assert_allclose(net3.predict(fast.inputs), want, atol=1e-8)


def test_fast_scalar_path_matches_the_previous_solver(net):
    q = np.linspace(-0.9, 0.9, 13)
    for qi in q:
        for w in (-0.5, 0.0, 0.4, 50.0, -50.0):
            new = solve_inverse(net, [[qi]], [[w]], state_names=["q"])
            old = inverse_baseline_loader.old.solve_inverse(net, [[qi]], [[w]], state_names=["q"])
            assert new.converged[0] == old.converged[0]
            if old.converged[0]:
                np.testing.assert_allclose(new.controls, old.controls, atol=1e-9)
            else:  # same best residual (to the old bounded search's tolerance)
                assert abs(new.residual[0, 0]) <= abs(old.residual[0, 0]) + 1e-6
                assert new.saturated[0, 0] == old.saturated[0, 0]


def test_solver_is_rebuilt_after_a_refit():
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(-1, 1, 40), rng.uniform(-1, 1, 40)])
    n = RBFNetwork(spread=0.5).fit(X, X[:, 1], bounds=[[-1, 1], [-1, 1]], input_names=["s", "u"])
    a = solve_inverse(n, [[0.0]], [[0.5]], state_names=["s"]).controls[0, 0]
    n.fit(X, -X[:, 1], bounds=[[-1, 1], [-1, 1]], input_names=["s", "u"])
    b = solve_inverse(n, [[0.0]], [[0.5]], state_names=["s"]).controls[0, 0]
    assert a == pytest.approx(0.5, abs=0.05) and b == pytest.approx(-0.5, abs=0.05)


def test_max_batch_refuses_large_requests(net):
    with pytest.raises(ValueError, match=r"20001 rows exceed max_batch=20000"):
        solve_inverse(net, np.zeros((20001, 1)), [[0.0]], state_names=["q"], max_batch=20000)
    with pytest.raises(ValueError, match="max_batch=10000"):
        solve_inverse(net, np.zeros((10001, 1)), [[0.0]], state_names=["q"])


def test_unreachable_batch_costs_a_bounded_number_of_network_calls(net, monkeypatch):
    """20,000 unreachable rows: the work is a few dozen vectorized network calls, not one
    bounded scalar solve (tens of calls) per row as before (27 s for 20,000 rows)."""
    calls = {"n": 0}
    orig = RBFNetwork.predict

    def counting(self, X):
        calls["n"] += 1
        return orig(self, X)

    monkeypatch.setattr(RBFNetwork, "predict", counting)
    q = np.random.default_rng(6).uniform(-1, 1, (20000, 1))
    res = solve_inverse(net, q, [[50.0]], state_names=["q"], max_batch=20000)
    assert not res.converged.any() and res.saturated.all()
    np.testing.assert_allclose(res.controls, 15.0)
    assert calls["n"] < 2000, calls["n"]  # before: ~40 per row (800,000)


def test_fast_path_checks_its_input(net):
    with pytest.raises(ValueError, match="finite"):
        solve_inverse(net, [[np.nan]], [[0.0]], state_names=["q"])
    with pytest.raises(ValueError, match="finite"):
        solve_inverse(net, [[0.0]], [[np.inf]], state_names=["q"])
    with pytest.raises(ValueError, match="state has 2 columns"):
        solve_inverse(net, [[0.0, 1.0]], [[0.0]], state_names=["q"])


@pytest.mark.parametrize("kind", ["anisotropic", "multiscale", "both"])
def test_fast_path_serves_learned_widths_without_falling_back(net, kind, monkeypatch):
    """Networks with one width per input (the default joint widths) or one per neuron
    (multi-scale): the fast scalar Newton models them as predict() does, so it converges
    itself (the general path is never needed) and agrees with the vectorized path."""
    from tilt_surrogate.inverse import InverseSolver

    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-1, 1, 60), rng.uniform(-15, 15, 60)])
    y = -2 * X[:, 0] + 0.3 * X[:, 1] - 0.004 * X[:, 1] ** 2
    from tilt_surrogate.batch import fit_batch

    lo, hi = np.array([-1.0, -15.0]), np.array([1.0, 15.0])
    factors = (0.5, 1.0, 2.0) if kind != "anisotropic" else None
    scale = np.array([2.5, 0.7]) if kind != "multiscale" else None  # what --width joint learns: a factor per input
    fit = fit_batch(((X - lo) / (hi - lo))[None], y[None, :, None], spread=0.3, max_neurons=40,
                    spread_factors=factors, input_scale=scale)
    m = RBFNetwork.from_batch(fit, 0, settings={"spread": 0.3, "spread_factors": factors}, lower=lo, upper=hi,
                              input_names=["q", "delta_lon"], output_names=["q_dot"])
    assert (m.input_scale_ is not None) == (scale is not None) and (np.ndim(m.width_) == 1) == (factors is not None)
    q = np.array([[0.3]])
    for u_true in (-9.0, 0.5, 11.0):
        wanted = m.predict(np.array([[0.3, u_true]]))
        slow = solve_inverse(m, q, wanted, state_names=["q"], method="vectorized")
        with monkeypatch.context() as mp:
            mp.setattr(InverseSolver, "_solve_vectorized",
                       lambda *a, **k: (_ for _ in ()).throw(AssertionError("fell back to the general path")))
            fast = solve_inverse(m, q, wanted, state_names=["q"])
        assert fast.converged[0] and slow.converged[0]
        assert fast.controls[0, 0] == pytest.approx(u_true, abs=1e-6)
        assert fast.controls[0, 0] == pytest.approx(slow.controls[0, 0], abs=1e-8)
        np.testing.assert_allclose(m.predict(fast.inputs), wanted, atol=1e-8)


def test_small_newton_step_equals_the_lu_solve_and_refuses_a_singular_jacobian():
    from tilt_surrogate.inverse import _solve_small

    rng = np.random.default_rng(7)
    for n in (1, 2, 3):
        for _ in range(200):
            J, r = rng.normal(size=(n, n)) + 3.0 * np.eye(n), rng.normal(size=n)
            assert np.allclose(_solve_small(J, r), np.linalg.solve(J, -r), rtol=1e-12, atol=1e-12)
        with pytest.raises(np.linalg.LinAlgError):
            _solve_small(np.zeros((n, n)), np.ones(n))
        with pytest.raises(np.linalg.LinAlgError):
            _solve_small(np.full((n, n), np.nan), np.ones(n))
