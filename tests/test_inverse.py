"""Inverse model: Newton on the analytic Jacobian, bounded fallback, saturation."""
import numpy as np
import pytest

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
