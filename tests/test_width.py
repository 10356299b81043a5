"""Width selection, multi-scale networks, the Sobol validation set, DE, and network files
(issue 10 items 1-5, issue 13 item 21)."""
import json
import math

import numpy as np
import pytest
from scipy.stats import qmc

from tilt_model import FunctionPlant
from tilt_optimizer.core.de import de
from tilt_optimizer.core.dpsork import dpsork
from tilt_optimizer.core.pattern import NetworkSettings, PatternProblem
from tilt_surrogate.rbf import NetworkFileError, RBFNetwork


def smooth_plant():
    # one smooth bump of known scale (sigma 0.35 of the box) in [0, 1]^2
    return FunctionPlant(lambda X: np.exp(-((X[:, 0] - 0.4) ** 2 + (X[:, 1] - 0.6) ** 2) / (2 * 0.35**2)),
                         bounds=[(0, 1), (0, 1)], name="smooth")


def pattern_of(prob, seed):
    return prob.random_patterns(1, np.random.default_rng(seed))[0][: prob.n_samples * prob.d]


def test_search_beats_a_fixed_wrong_width_and_is_the_best_of_its_candidates():
    plant = smooth_plant()
    wrong = 0.03  # far too narrow for a field of scale 0.35 with 20 samples
    fixed = PatternProblem(plant, 20, (21, 21), n_test=100,
                           network=NetworkSettings(spread=wrong, max_neurons=19, width="rule"))
    search = PatternProblem(plant, 20, (21, 21), n_test=100,
                            network=NetworkSettings(spread=wrong, max_neurons=19, width="search",
                                                    spread_range=(1.0, 64.0)))
    x = pattern_of(fixed, 3)
    bad, good = fixed.score(x), search.score(x)
    assert good.width_method == "search" and bad.width_method == "rule"
    assert good.spread > 4 * wrong
    assert good.mse < 0.01 * bad.mse
    assert good.test_mse < 0.01 * bad.test_mse
    # brute force: no spread of the quarter-octave candidate set does better
    for f in 2.0 ** np.linspace(0.0, 6.0, 25):
        one = PatternProblem(plant, 20, (21, 21), n_test=10,
                             network=NetworkSettings(spread=wrong * f, max_neurons=19, width="rule"))
        assert good.mse <= one.score(x).mse * (1 + 1e-9)


def test_anisotropic_selection_is_wide_along_the_input_the_field_ignores():
    plant = FunctionPlant(lambda X: np.sin(5.0 * X[:, 1]) + 0.0 * X[:, 0], bounds=[(0, 1), (0, 1)], name="ridge")
    prob = PatternProblem(plant, 16, (17, 17), n_test=50, network=NetworkSettings.rule(16, 2, width="joint"))
    sc = prob.score(pattern_of(prob, 4))
    assert sc.width_method == "joint" and len(sc.spread) == 2
    assert sc.spread[0] > 2.0 * sc.spread[1]
    iso = PatternProblem(plant, 16, (17, 17), n_test=50,
                         network=NetworkSettings.rule(16, 2, width="joint", anisotropic=False)).score(
        pattern_of(prob, 4))
    assert isinstance(iso.spread, float) and sc.mse <= iso.mse


def test_multiscale_picks_narrow_neurons_for_a_narrow_bump():
    def field(x):
        return np.sin(2.0 * x) + np.exp(-((x - 0.5) ** 2) / (2 * 0.02**2))  # bump: sigma 0.02

    x = np.sort(np.concatenate([np.linspace(0.0, 1.0, 21), 0.5 + np.linspace(-0.04, 0.04, 5)]))
    net = RBFNetwork(spread=0.2, max_neurons=6, spread_factors=(0.125, 1.0, 4.0)).fit(x[:, None], field(x))
    spreads, c = net.spreads_, net.centers_[:, 0]
    assert net.width_method_ == "multiscale"
    narrow = np.flatnonzero(np.isclose(spreads, 0.025))
    assert narrow.size and c[narrow[0]] == pytest.approx(0.5)  # the first narrow neuron is on the bump
    assert spreads.max() == pytest.approx(0.8)  # and wide ones carry the smooth part
    xt = np.linspace(0, 1, 1001)[:, None]
    one = RBFNetwork(spread=0.2, max_neurons=6).fit(x[:, None], field(x))
    err = np.mean((net.predict(xt)[:, 0] - field(xt[:, 0])) ** 2)
    assert err < 0.01 * np.mean((one.predict(xt)[:, 0] - field(xt[:, 0])) ** 2)


def test_joint_and_de_runs_are_exactly_reproducible():
    plant = smooth_plant()
    prob = PatternProblem(plant, 8, (9, 9), n_test=20)
    assert prob.width_method == "joint" and prob.dimension == 8 * 2 + 2
    for method in (dpsork, de):
        a = method(prob, prob.particle_bounds, n_particles=10, max_generations=15, seed=7)
        b = method(prob, prob.particle_bounds, n_particles=10, max_generations=15, seed=7)
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.elite_fun, b.elite_fun)
        sa, sb = prob.score(a.x), prob.score(b.x)
        assert sa.mse == sb.mse and sa.spread == sb.spread
        assert sa.mse <= a.fun * (1 + 1e-9)  # the final selection has the carried spreads as a candidate


def test_de_budget_and_result_shape():
    def sphere(X):
        return np.sum((X - 0.25) ** 2, axis=1)

    res = de(sphere, [(-1, 1)] * 3, n_particles=20, max_generations=40, seed=2)
    assert res.method == "de" and res.nfev == 20 * 40 and res.nit == 40
    assert res.elite_fun.shape == (40,) and np.all(np.diff(res.elite_fun) <= 0)
    assert res.fun == pytest.approx(sphere(res.x[None])[0]) and np.all(np.abs(res.x) <= 1)
    assert res.fun < 1e-3
    stop = de(sphere, [(-1, 1)] * 3, n_particles=20, max_generations=40, seed=2,
              callback=lambda s: s.generation >= 5)
    assert stop.nit == 5 and stop.message == "stopped by callback"
    with pytest.raises(ValueError, match="n_particles"):
        de(sphere, [(-1, 1)] * 3, n_particles=3)


def bump3():
    return FunctionPlant(lambda X: X[:, 0] + np.exp(-np.sum((X - 0.5) ** 2, axis=1) / (2 * 0.2**2)),
                         bounds=[(0, 1)] * 3, name="bump3")


def test_sobol_validation_equals_brute_force():
    plant = bump3()
    big = PatternProblem(plant, 12, (20, 20, 20), n_test=10, network=NetworkSettings.rule(12, 3))
    small = PatternProblem(plant, 12, (10, 10, 10), n_test=10, network=NetworkSettings.rule(12, 3))
    assert big.validation == "sobol" and big.grid.shape == (4096, 3)
    assert small.validation == "grid" and small.grid.shape == (1000, 3)
    prob = PatternProblem(plant, 12, (5, 5, 5), n_test=10, validation="sobol", n_validation=256,
                          validation_seed=11, network=NetworkSettings.rule(12, 3))
    pts = qmc.Sobol(d=3, scramble=True, seed=11).random(256)
    np.testing.assert_array_equal(prob.grid, pts)
    X = prob.random_patterns(3, np.random.default_rng(0))
    f = prob.fitness(X)
    truth = plant.evaluate(pts)
    for p in range(3):
        net = prob.score(X[p]).network
        assert f[p] == pytest.approx(np.mean((net.predict(pts) - truth) ** 2), rel=1e-10)


def test_network_files_round_trip_with_width_method(tmp_path):
    plant = bump3()
    for width in ("joint", "search", "multiscale", "joint-multiscale", "adaptive", "rule"):
        prob = PatternProblem(plant, 12, (6, 6, 6), n_test=20, network=NetworkSettings.rule(12, 3, width=width))
        sc = prob.score(pattern_of(prob, 1))
        path = tmp_path / f"{width}.json"
        sc.network.save(path)
        data = json.loads(path.read_text())
        assert data["version"] == 2 and data["training"]["width_method"] == sc.width_method
        assert sc.width_method.split("/")[0] == width  # "adaptive/joint" or "adaptive/multiscale"
        back = RBFNetwork.load(path)
        assert back.width_method_ == sc.width_method
        np.testing.assert_array_equal(back.predict(prob.test_points), sc.network.predict(prob.test_points))
        np.testing.assert_allclose(back.predict(prob.test_points), prob.test_truth, atol=1.0)
        if sc.width_method in ("multiscale", "joint-multiscale", "adaptive/multiscale"):
            assert "widths" in data and len(data["widths"]) == back.n_neurons
        np.testing.assert_array_equal(back.jacobian(prob.test_points[:5]), sc.network.jacobian(prob.test_points[:5]))
    # a version 1 file (no width_method) still reads
    old = RBFNetwork(spread=0.3).fit(prob.test_points, prob.test_truth, bounds=plant.bounds).to_dict()
    old["version"] = 1
    del old["training"]["width_method"], old["training"]["spread_factors"]
    (tmp_path / "v1.json").write_text(json.dumps(old))
    v1 = RBFNetwork.load(tmp_path / "v1.json")
    assert v1.width_method_ == "fixed" and v1.spread_ == 0.3


def test_a_reported_multiscale_network_is_the_better_of_the_dictionary_and_the_joint_selection():
    # the multi-scale OLS by training error can keep neurons narrower than a space-filling
    # pattern's spacing; the reported network (optimized pattern and baselines alike) is the
    # better by validation MSE of that fit and the joint final selection
    plant = bump3()
    ms = PatternProblem(plant, 24, (8, 8, 8), n_test=50, network=NetworkSettings.rule(24, 3, width="multiscale"))
    joint = PatternProblem(plant, 24, (8, 8, 8), n_test=50, network=NetworkSettings.rule(24, 3, width="joint"))
    kinds = set()
    for seed in range(6):
        pat = pattern_of(ms, seed)
        sc = ms.score(pat)
        Y, _ = ms._samples(pat.reshape(1, 24, 3))
        plain = ms._validation_mse(ms._fit((pat.reshape(1, 24, 3) - ms.lower) / ms.span, Y, ms.network.spread,
                                           multiscale=True))[0]
        j = joint.score(pat).mse
        assert sc.mse == pytest.approx(min(plain, j), rel=1e-9, abs=1e-15)
        assert sc.width_method == ("multiscale" if plain < j else "multiscale/joint")
        kinds.add(sc.width_method)
        training = sc.network.to_dict()["training"]
        # the file says which network it is: a joint one carries no dictionary, a multi-scale one does
        assert (training.get("spread_factors") is not None) == (sc.width_method == "multiscale")
        assert ("widths" in sc.network.to_dict()) == (sc.width_method == "multiscale")
        assert ms.fitness(pat[None])[0] == pytest.approx(plain, rel=1e-12)  # the fitness keeps the dictionary
    assert kinds == {"multiscale", "multiscale/joint"}  # both happen on these patterns


def test_multiscale_neurons_are_never_narrower_than_their_samples_gap():
    # a space-filling pattern on a field with a narrow bump: the OLS by training error takes
    # neurons far narrower than the spacing (each fits one sample); the guard refuses them
    from tilt_model.plants import get_plant
    from tilt_surrogate.batch import _sqdist, fit_batch, predict_batch

    plant = get_plant("bump3")
    Z = qmc.LatinHypercube(d=3, seed=3).random(60)
    Y = plant.evaluate(Z).reshape(60, 1)
    V = qmc.Sobol(d=3, seed=5).random(2048)
    truth = plant.evaluate(V).reshape(-1, 1)
    D2 = _sqdist(Z[None], Z[None])[0]
    np.fill_diagonal(D2, np.inf)
    gap = np.sqrt(D2.min(axis=1))
    out = {}
    for ratio in (0.0, 1.0):
        f = fit_batch(Z[None], Y[None], spread=60 ** (-1 / 3), max_neurons=59,
                      spread_factors=(0.125, 0.25, 0.5, 1, 2, 4, 8, 16, 32), min_width_ratio=ratio)
        centres = f.centers[0][f.active[0]]
        sample = [int(np.flatnonzero(np.all(Z == c, axis=1))[0]) for c in centres]
        out[ratio] = (f.width_of(0) / gap[sample], float(np.mean((predict_batch(f, V)[0] - truth) ** 2)))
    assert out[1.0][0].min() >= 1.0 and out[0.0][0].min() < 0.5  # the guard holds; without it, spikes
    assert out[1.0][1] < 0.1 * out[0.0][1]  # and the fit between the samples is far better
    net = RBFNetwork(spread=0.3, max_neurons=20, spread_factors=(0.25, 1.0, 4.0)).fit(Z, Y[:, 0])
    d = net.to_dict()
    assert d["training"]["min_width_ratio"] == 1.0 and net.get_params()["min_width_ratio"] == 1.0
    for bad in (-1.0, float("nan")):
        with pytest.raises(NetworkFileError, match="min_width_ratio"):
            RBFNetwork.from_dict(dict(d, training=dict(d["training"], min_width_ratio=bad)))
    with pytest.raises(ValueError, match="min_width_ratio must be finite"):
        fit_batch(Z[None], Y[None], spread=0.3, spread_factors=(0.5, 1.0), min_width_ratio=float("inf"))
    del d["training"]["min_width_ratio"]  # a file from before the guard: trained without it
    assert RBFNetwork.from_dict(d).min_width_ratio == 0.0
    # with per-input widths the gap is measured where the design is: the inputs over input_scale
    scale = np.array([3.0, 1.0, 0.5])
    f = fit_batch(Z[None], Y[None], spread=0.3, max_neurons=30, spread_factors=(0.125, 0.5, 2.0), input_scale=scale)
    D2s = _sqdist((Z / scale)[None], (Z / scale)[None])[0]
    np.fill_diagonal(D2s, np.inf)
    centres = f.centers[0][f.active[0]]
    sample = [int(np.flatnonzero(np.all(Z == c, axis=1))[0]) for c in centres]
    assert np.all(f.width_of(0) >= np.sqrt(D2s.min(axis=1))[sample])


def test_jacobian_of_anisotropic_and_multiscale_networks_matches_differences():
    plant = smooth_plant()
    for width in ("joint", "multiscale", "joint-multiscale"):
        prob = PatternProblem(plant, 14, (9, 9), n_test=5, network=NetworkSettings.rule(14, 2, width=width))
        net = prob.score(pattern_of(prob, 2)).network
        X = np.array([[0.3, 0.7], [0.55, 0.2]])
        h = 1e-6
        J = net.jacobian(X)
        for i in range(2):
            e = np.zeros(2)
            e[i] = h
            fd = (net.predict(X + e) - net.predict(X - e)) / (2 * h)
            np.testing.assert_allclose(J[:, :, i], fd, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("name, edit, match", [
    ("inf_width", lambda d: d.update(width=math.inf), "non-finite width"),
    ("tiny_width", lambda d: d.update(width=1e-300), "outside"),
    ("huge_bounds", lambda d: d["inputs"][0].update(lower=-1e308, upper=1e308), "huge input bounds"),
    ("no_inputs", lambda d: d.update(inputs=[], centers=[[] for _ in d["centers"]]), "at least one input and one output"),
    ("no_outputs", lambda d: d.update(outputs=[], weights=[[] for _ in d["weights"]], bias=[]),
     "at least one input and one output"),
    ("inf_bound", lambda d: d["inputs"][1].update(upper=math.inf), "non-finite"),
    ("nan_scale", lambda d: d.update(input_scale=[math.nan, 1.0]), "input_scale"),
])
def test_network_files_that_must_be_refused(tmp_path, name, edit, match):
    X = np.random.default_rng(0).uniform(size=(12, 2))
    d = RBFNetwork(spread=0.4).fit(X, X[:, :1] ** 2, bounds=[(0, 1), (0, 1)]).to_dict()
    edit(d)
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(d))  # writes Infinity / NaN as Python's json does
    with pytest.raises(NetworkFileError, match=match):
        RBFNetwork.load(path)


def test_bad_width_settings_are_refused():
    with pytest.raises(ValueError, match="unknown width method"):
        NetworkSettings(spread=0.2, max_neurons=5, width="magic")
    with pytest.raises(ValueError, match="spread_range"):
        NetworkSettings(spread=0.2, max_neurons=5, spread_range=(2.0, 4.0))
    with pytest.raises(ValueError, match="validation"):
        PatternProblem(smooth_plant(), 5, (5, 5), validation="random")


def test_adaptive_mode_coordinate_picks_the_network_kind():
    plant = bump3()
    ad = PatternProblem(plant, 12, (6, 6, 6), n_test=10, network=NetworkSettings.rule(12, 3, width="adaptive"))
    kinds = {w: PatternProblem(plant, 12, (6, 6, 6), n_test=10, network=NetworkSettings.rule(12, 3, width=w))
             for w in ("joint", "joint-multiscale")}
    assert ad.dimension == 12 * 3 + 3 + 1 and tuple(ad.particle_bounds[-1]) == (0.0, 1.0)
    x = ad.random_patterns(2, np.random.default_rng(5))
    x[:, 36:39] = [[0.5, -1.0, 1.5], [2.0, 0.0, -0.5]]
    x[:, -1] = [0.2, 0.8]  # single-scale, then multi-scale
    f = ad.fitness(x)
    assert f[0] == kinds["joint"].fitness(x[:1, :-1])[0]
    assert f[1] == kinds["joint-multiscale"].fitness(x[1:, :-1])[0]
    assert f[0] != f[1]


def test_forward_selection_is_not_decided_by_rounding():
    # At the last step of an interpolating fit every remaining candidate removes the whole
    # residual, and their computed gains differ by rounding alone: a change of the targets
    # in the 14th digit must not change a single choice (with the multi-scale dictionary it
    # changed 46-80 of 340 networks, and their validation MSE by up to 38 %, before the
    # ties were judged against the targets' energy: batch.TIE_ENERGY_FRACTION)
    from tilt_model.plants import get_plant
    from tilt_surrogate.batch import fit_batch, predict_batch

    plant = get_plant("bump3")
    rng = np.random.default_rng(11)
    Z = rng.uniform(size=(16, 60, 3))
    Y = plant.evaluate(Z.reshape(-1, 3)).reshape(16, 60, 1)
    V = qmc.Sobol(d=3, seed=5).random(1024)
    scale = 2.0 ** rng.uniform(-1.0, 1.5, size=(16, 3))
    for factors in (None, (0.125, 0.25, 0.5, 1.0)):
        a = fit_batch(Z, Y, spread=0.26, max_neurons=59, spread_factors=factors, input_scale=scale)
        b = fit_batch(Z, Y * (1.0 + 1e-14), spread=0.26, max_neurons=59, spread_factors=factors, input_scale=scale)
        assert np.array_equal(a.active, b.active) and np.array_equal(a.centers, b.centers)
        assert np.array_equal(np.asarray(a.width), np.asarray(b.width))
        pa, pb = predict_batch(a, V), predict_batch(b, V)
        assert np.allclose(pa, pb, rtol=0, atol=1e-9 * np.abs(pa).max())


def test_forward_selection_stops_at_the_goal_and_only_there():
    # newrb's goal: a network stops once its training MSE is at most mse_goal (the residual
    # energy tracked by rank-one updates); without a goal only targets the bias fits exactly
    # stop, and every other network takes all N - 1 neurons
    from tilt_surrogate.batch import fit_batch

    rng = np.random.default_rng(5)
    Z = rng.uniform(size=(6, 30, 2))
    Y = np.sin(3.0 * Z[:, :, :1]) + Z[:, :, 1:] ** 2
    Y[0] = 0.7  # a constant field: the bias alone, no neuron
    free = fit_batch(Z, Y, spread=0.15, max_neurons=29)
    assert free.n_neurons[0] == 0 and np.allclose(free.bias[0], 0.7)
    assert np.all(free.n_neurons[1:] == 29)
    goal = 1e-4
    stopped = fit_batch(Z, Y, spread=0.15, max_neurons=29, mse_goal=goal)
    assert np.all(stopped.n_neurons[1:] < 29) and np.all(stopped.train_mse <= goal)
    for p in range(1, 6):  # the first step that meets the goal: one neuron fewer misses it
        m = int(stopped.n_neurons[p])
        one_less = fit_batch(Z[p:p + 1], Y[p:p + 1], spread=0.15, max_neurons=m - 1)
        assert one_less.train_mse[0] > goal
