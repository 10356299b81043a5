"""The RBF network: training, batch equivalence, Jacobian, files."""
import json

import numpy as np
import pytest

from tilt_surrogate.rbf import (
    FILE_VERSION,
    NetworkFileError,
    NotFittedError,
    RBFNetwork,
    _design,
    default_max_neurons,
    default_spread,
    fit_batch,
    predict_batch,
    predict_grid_batch,
)

BOUNDS = [[-2.0, 2.0], [18.0, 22.0]]


def peaks(X):
    return (X[:, 0] * np.exp(-X[:, 0] ** 2 - (X[:, 1] - 20) ** 2))[:, None]


@pytest.fixture
def data():
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.uniform(-2, 2, 40), rng.uniform(18, 22, 40)])
    return X, np.hstack([peaks(X), X[:, :1] ** 2])


def test_nothing_learned_before_fit():
    net = RBFNetwork(spread=0.3)
    assert "unfitted" in repr(net)
    with pytest.raises(NotFittedError):
        net.predict(np.zeros((1, 2)))


def test_ols_weights_are_least_squares_on_chosen_centres(data):
    X, Y = data
    net = RBFNetwork(spread=0.2, max_neurons=15).fit(X, Y, bounds=BOUNDS)
    assert net.n_neurons == 15
    Z = (X - net.lower_) / (net.upper_ - net.lower_)
    A = np.hstack([np.ones((len(X), 1)), _design(Z, net.centers_, net.width_)])
    coef, *_ = np.linalg.lstsq(A, Y, rcond=None)
    np.testing.assert_allclose(net.weights_, coef[1:], atol=1e-9)
    np.testing.assert_allclose(net.bias_, coef[0], atol=1e-9)


def test_more_neurons_never_fit_worse(data):
    X, Y = data
    mses = [RBFNetwork(spread=0.2, max_neurons=m).fit(X, Y, bounds=BOUNDS).train_mse_ for m in (2, 5, 10, 20, 39)]
    assert all(b <= a + 1e-15 for a, b in zip(mses, mses[1:]))


def test_mse_goal_stops_early(data):
    X, Y = data
    full = RBFNetwork(spread=0.2).fit(X, Y, bounds=BOUNDS)
    goal = RBFNetwork(spread=0.2, mse_goal=1e-3).fit(X, Y, bounds=BOUNDS)
    assert goal.n_neurons < full.n_neurons
    assert goal.train_mse_ <= 1e-3


def test_exact_design_interpolates(data):
    X, Y = data
    net = RBFNetwork(spread=0.2, method="exact").fit(X, Y, bounds=BOUNDS)
    np.testing.assert_allclose(net.predict(X), Y, atol=1e-8)


def test_basis_is_half_at_spread():
    net = RBFNetwork(spread=0.25, method="exact")
    net.fit(np.array([[0.0], [1.0]]), np.array([[0.0], [1.0]]), bounds=[[0.0, 1.0]])
    h = _design(np.array([[0.25]]), np.array([[0.0]]), net.width_)
    assert h[0, 0] == pytest.approx(0.5)


def test_batch_fit_equals_single_fits(data):
    X, Y = data
    rng = np.random.default_rng(0)
    Zs = rng.uniform(size=(4, 12, 2))
    Ys = np.sin(5 * Zs[..., :1]) + Zs[..., 1:]
    fit = fit_batch(Zs, Ys, spread=0.3, max_neurons=8)
    G = rng.uniform(size=(50, 2))
    pb = predict_batch(fit, G)
    for p in range(4):
        net = RBFNetwork(spread=0.3, max_neurons=8).fit(Zs[p], Ys[p], bounds=[[0, 1], [0, 1]])
        np.testing.assert_allclose(net.predict(G), pb[p], rtol=1e-10, atol=1e-12)


def test_separable_grid_prediction_equals_pointwise():
    rng = np.random.default_rng(1)
    for d in (2, 3):
        Z = rng.uniform(size=(3, 15, d))
        fit = fit_batch(Z, rng.normal(size=(3, 15, 2)), spread=0.4, max_neurons=10)
        axes = [np.linspace(0, 1, 7 + i) for i in range(d)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, d)
        np.testing.assert_allclose(predict_grid_batch(fit, axes), predict_batch(fit, grid), atol=1e-11)


def test_jacobian_matches_central_differences(data):
    X, Y = data
    net = RBFNetwork(spread=0.2).fit(X, Y, bounds=BOUNDS)
    pts = X[:5] * 0.9 + np.array([0.0, 2.0])
    J = net.jacobian(pts)
    assert J.shape == (5, 2, 2)
    for j, h in enumerate((1e-5, 1e-5)):
        e = np.zeros(2)
        e[j] = h
        fd = (net.predict(pts + e) - net.predict(pts - e)) / (2 * h)
        np.testing.assert_allclose(J[:, :, j], fd, rtol=1e-5, atol=1e-7)


def test_default_rules():
    assert default_spread(40, 2) == pytest.approx(40 ** -0.5)
    assert default_max_neurons(17) == 16  # the paper's 16 neurons for 17 samples
    assert default_max_neurons(1) == 1


def test_save_load_round_trip(tmp_path, data):
    X, Y = data
    net = RBFNetwork(spread=0.2, max_neurons=20).fit(X, Y, bounds=BOUNDS, input_names=["x", "y"],
                                                      output_names=["z", "x2"], input_units=["m", "s"])
    path = tmp_path / "net.json"
    net.save(path)
    back = RBFNetwork.load(path)
    np.testing.assert_array_equal(back.predict(X), net.predict(X))
    assert back.input_names == ["x", "y"] and back.input_units_ == ["m", "s"]
    assert json.loads(path.read_text())["training"]["max_neurons"] == 20


def test_bad_files_are_refused(tmp_path, data):
    X, Y = data
    good = tmp_path / "good.json"
    RBFNetwork(spread=0.2).fit(X, Y, bounds=BOUNDS).save(good)
    text = good.read_text()
    cases = {
        "empty.json": ("", "empty"),
        "trunc.json": (text[: len(text) // 2], "truncated or not JSON"),
        "foreign.json": (json.dumps({"hello": 1}), "not a tilt-rbf-network"),
        "newer.json": (text.replace(f'"version": {FILE_VERSION}', '"version": 99'), "newer than this suite"),
        "damaged.json": (text.replace('"centers"', '"centres"'), "damaged or incomplete"),
    }
    for name, (content, match) in cases.items():
        p = tmp_path / name
        p.write_text(content)
        with pytest.raises(NetworkFileError, match=match):
            RBFNetwork.load(p)
    (tmp_path / "bin.json").write_bytes(b"\x89PNG\r\n\x00\xff")
    with pytest.raises(NetworkFileError):
        RBFNetwork.load(tmp_path / "bin.json")
    with pytest.raises(NetworkFileError, match="cannot read"):
        RBFNetwork.load(tmp_path / "missing.json")


def test_predict_rejects_bad_shapes(data):
    X, Y = data
    net = RBFNetwork(spread=0.2).fit(X, Y, bounds=BOUNDS)
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        net.predict(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        net.predict(np.array([[np.nan, 20.0]]))


def test_points_far_outside_give_the_bias_without_overflow(data):
    """Far from every centre all Gaussians are 0: the output is the bias, the Jacobian 0,
    and 1e200 does not overflow the squared distances (no RuntimeWarning), on the
    coordinate-sum and the matrix-product design paths alike; inside, nothing changes."""
    X, Y = data
    rng = np.random.default_rng(5)
    X3 = rng.uniform(0.0, 1.0, (60, 3))
    nets = [RBFNetwork(spread=0.2).fit(X, Y, bounds=BOUNDS),
            RBFNetwork(spread=0.3).fit(X3, np.sin(3 * X3).sum(axis=1, keepdims=True), bounds=[[0.0, 1.0]] * 3)]
    for net in nets:
        d = net.n_inputs
        far = np.vstack([np.full((1, d), 1e200), np.full((1, d), -1e200), np.full((1, d), 1e6)]
                        + [np.full((50, d), 1e200)])  # 53 x M pairs: past GEMM_PAIRS at d = 3
        with np.errstate(over="raise", invalid="raise", divide="raise"):
            Yfar = net.predict(far)
            Jfar = net.jacobian(far)
        np.testing.assert_array_equal(Yfar, np.broadcast_to(net.bias_, Yfar.shape))
        np.testing.assert_array_equal(Jfar, 0.0)
        inside = net.bounds[:, 0] + rng.uniform(0, 1, (80, d)) * (net.bounds[:, 1] - net.bounds[:, 0])
        Z = (inside - net.lower_) / (net.upper_ - net.lower_)
        H = np.exp(-0.5 * ((Z[:, None, :] - net.centers_[None]) ** 2).sum(axis=2) / net.width_**2)
        np.testing.assert_allclose(net.predict(inside), H @ net.weights_ + net.bias_, rtol=1e-12, atol=1e-12)


def _old_predict_and_jacobian(net, X):
    """predict and jacobian as they were before far points were moved in (session 7 code)."""
    a = net._scale
    Z = (X - net.lower_) / (net.upper_ - net.lower_)
    Y = _design(Z / a, net.centers_ / a, net.width_) @ net.weights_ + net.bias_
    w2 = np.broadcast_to(np.asarray(net.width_, dtype=float) ** 2, (net.n_neurons,))
    diff = (Z[:, None, :] - net.centers_[None, :, :]) / a
    H = np.exp(-0.5 * np.sum(diff**2, axis=2) / w2)
    J = np.einsum("mk,nmd->nkd", net.weights_, -(H[:, :, None] * diff / a) / w2[None, :, None])
    return Y, J / (net.upper_ - net.lower_)


@pytest.mark.parametrize("d", [2, 3])
def test_moving_far_points_in_changes_no_bit_near_the_box(data, d):
    """Anisotropic, one width per neuron, both design paths (3 inputs x 80 points x 59
    neurons passes GEMM_PAIRS): inside the box and up to a box length outside it, predict and
    jacobian equal the formulas without the clip bit for bit; a network without neurons gives
    its bias."""
    rng = np.random.default_rng(11)
    Xt = rng.uniform(0.0, 1.0, (60, d))
    net = RBFNetwork(spread=0.3).fit(Xt, np.sin(3 * Xt).sum(axis=1, keepdims=True), bounds=[[0.0, 1.0]] * d)
    doc = net.to_dict()
    doc["input_scale"] = [1.37, 0.61, 2.9][:d]
    doc.pop("width")
    doc["widths"] = list(rng.uniform(0.05, 0.4, net.n_neurons))
    net = RBFNetwork.from_dict(doc)
    X = rng.uniform(-1.0, 2.0, (80, d))
    Y_old, J_old = _old_predict_and_jacobian(net, X)
    np.testing.assert_array_equal(net.predict(X), Y_old)
    np.testing.assert_array_equal(net.jacobian(X), J_old)
    const = RBFNetwork(spread=0.15, mse_goal=1e-20).fit(Xt, np.full((60, 1), 0.5), bounds=[[0.0, 1.0]] * d)
    assert const.n_neurons == 0
    np.testing.assert_array_equal(const.predict(np.vstack([X, np.full((1, d), 1e300)])),
                                  np.broadcast_to(const.bias_, (81, 1)))
    assert const.jacobian(X).shape == (80, 1, d)


def test_one_spread_per_network_equals_separate_fits():
    rng = np.random.default_rng(5)
    Z = rng.uniform(size=(3, 14, 2))
    Y = np.sin(4 * Z[..., :1]) * Z[..., 1:]
    spreads = np.array([0.15, 0.3, 0.6])
    fit = fit_batch(Z, Y, spread=spreads, max_neurons=10)
    G = [np.linspace(0, 1, 9), np.linspace(0, 1, 7)]
    grid = np.stack(np.meshgrid(*G, indexing="ij"), -1).reshape(-1, 2)
    for p, s in enumerate(spreads):
        one = fit_batch(Z[p:p + 1], Y[p:p + 1], spread=float(s), max_neurons=10)
        np.testing.assert_allclose(fit.weights[p], one.weights[0], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(predict_grid_batch(fit, G)[p], predict_batch(one, grid)[0], atol=1e-11)
    with pytest.raises(ValueError, match="positive"):
        fit_batch(Z, Y, spread=np.array([0.1, -0.1, 0.2]), max_neurons=5)


def test_large_design_matrix_form_equals_the_distance_form():
    """The 3+-input design matrix on many points (one matmul of augmented vectors, then exp)
    against exp(-|a - c|^2 / 2 s^2) from the coordinate distances, for every width layout
    the batch code passes: one width, one per network, one per neuron; shared and
    per-network points."""
    from tilt_surrogate.batch import GEMM_PAIRS, _sqdist

    rng = np.random.default_rng(3)
    P, G, M, d = 3, 2048, 40, 4
    assert G * M >= GEMM_PAIRS  # the matrix-product path is the one under test
    centers = rng.uniform(size=(P, M, d))
    for points in (rng.uniform(size=(G, d)), rng.uniform(size=(P, G, d))):
        for width in (0.2, rng.uniform(0.05, 0.5, (P, 1, 1)), rng.uniform(0.05, 0.5, (P, 1, M))):
            h = _design(points, centers, width)
            a = points if points.ndim == 3 else np.broadcast_to(points, (P, G, d))
            ref = np.exp(-0.5 * _sqdist(a, centers) / np.asarray(width) ** 2)
            assert h.shape == (P, G, M)
            assert np.max(np.abs(h - ref)) < 1e-12
            assert np.all(h <= 1.0 + 1e-12) and np.all(h >= 0.0)


def test_design_matrix_with_points_on_the_centres_and_one_network():
    """fit_batch's own use: the samples are the centres (h = 1 on the diagonal, up to
    rounding in the matrix-product form); and rbf.py's unbatched layout, 2-D centres with
    one width per neuron."""
    from tilt_surrogate.batch import GEMM_PAIRS, _sqdist

    rng = np.random.default_rng(4)
    Z = rng.uniform(size=(2, 300, 3))
    assert 300 * 300 >= GEMM_PAIRS
    h = _design(Z, Z, 0.05)
    assert np.max(np.abs(np.diagonal(h, axis1=1, axis2=2) - 1.0)) < 1e-12
    assert np.max(np.abs(h - np.exp(-0.5 * _sqdist(Z, Z) / 0.05 ** 2))) < 1e-12
    pts, centres, widths = rng.uniform(size=(3000, 4)), rng.uniform(size=(30, 4)), rng.uniform(0.1, 0.4, 30)
    h1 = _design(pts, centres, widths)
    assert h1.shape == (3000, 30)
    assert np.max(np.abs(h1 - np.exp(-0.5 * _sqdist(pts, centres) / widths ** 2))) < 1e-12
