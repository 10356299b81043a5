"""The ROS model client (RosModelPlant) and the optimizer node's run_case service."""
import json
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")

import numpy as np  # noqa: E402

import ros_env  # noqa: E402

ros_env.importorskip("tilt_interfaces")

ros_env.setup(__name__)

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from tilt_interfaces.msg import OptimizerProgress, RunConfig, RunResult  # noqa: E402
from tilt_interfaces.srv import RunCase  # noqa: E402

from tilt_model import PlantError, get_plant  # noqa: E402
from tilt_model.model_node import ModelNode  # noqa: E402
from tilt_optimizer.ros.ros_client import ModelServiceError, RosModelPlant  # noqa: E402


@pytest.fixture(scope="module")
def ctx():
    with ros_env.ros_context(__name__) as c:
        yield c


@pytest.fixture(scope="module")
def model_nodes(ctx):
    nodes = {ns: ros_env.SpinThread(ModelNode(context=ctx, namespace=ns)) for ns in ("/m1", "/m2")}
    yield {ns: s.node for ns, s in nodes.items()}
    for s in nodes.values():
        s.close()


def _points(plant, n, seed=0):
    return np.random.default_rng(seed).uniform(plant.bounds[:, 0], plant.bounds[:, 1], size=(n, plant.input_dim))


def test_same_numbers_as_in_process(ctx, model_nodes):
    for name in ("peaks", "vanderpol"):
        local = get_plant(name)
        X = _points(local, 64)
        with RosModelPlant(name, context=ctx, namespaces=["/m1"], timeout=5.0) as remote:
            assert remote.input_names == local.input_names and remote.output_names == local.output_names
            np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
            assert remote.n_calls == 1


def test_case_plant_through_the_service(ctx, model_nodes):
    from tilt_optimizer.experiments.cases import get_case

    local = get_case("xv15-early").plant()
    X = _points(local, 30, seed=8)
    with RosModelPlant("xv15-early", context=ctx, namespaces=["/m1"], timeout=10.0) as remote:
        assert remote.input_names == local.input_names
        np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
    # split over two nodes: the same numbers as the in-process plant on the same parts
    # (the XV-15 trim is not bit-identical across batch sizes: ~1e-16 differences)
    with RosModelPlant("xv15-early", context=ctx, namespaces=["/m1", "/m2"], timeout=10.0) as remote:
        np.testing.assert_array_equal(remote.evaluate(X), np.vstack([local.evaluate(X[:15]), local.evaluate(X[15:])]))
        np.testing.assert_allclose(remote.evaluate(X), local.evaluate(X), rtol=1e-12, atol=1e-14)


def test_batch_split_over_two_model_nodes(ctx, model_nodes):
    local = get_plant("peaks")
    X = _points(local, 101, seed=3)
    before = {ns: n.n_requests for ns, n in model_nodes.items()}
    with RosModelPlant("peaks", context=ctx, namespaces=["/m1", "/m2"], timeout=5.0) as remote:
        np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
        assert remote.n_calls == 2
        # max_rows_per_call splits further
        remote.max_rows_per_call = 10
        np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
    for ns, n in model_nodes.items():
        assert n.n_requests > before[ns]


def test_client_splits_finer_when_model_node_max_batch_is_smaller(ctx):
    from rclpy.parameter import Parameter

    local = get_plant("peaks")
    server = ros_env.SpinThread(ModelNode(context=ctx, namespace="/m5",
                                          parameter_overrides=[Parameter("max_batch", value=30)]))
    try:
        with RosModelPlant("peaks", context=ctx, namespaces=["/m5"], timeout=5.0) as remote:
            X = _points(local, 100, seed=9)
            np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
            assert remote.max_rows_per_call == 30
    finally:
        server.close()


def test_refused_request_raises_plant_error(ctx, model_nodes):
    with RosModelPlant("no_such_plant", template=get_plant("peaks"), context=ctx, namespaces=["/m1"],
                       timeout=5.0) as remote:
        with pytest.raises(PlantError, match="unknown plant 'no_such_plant'"):
            remote.evaluate(np.array([[0.0, 20.0]]))


def test_model_node_restarted_mid_sequence(ctx):
    local = get_plant("peaks")
    server = ros_env.SpinThread(ModelNode(context=ctx, namespace="/m3"))
    remote = RosModelPlant("peaks", context=ctx, namespaces=["/m3"], timeout=1.0, retries=8)
    try:
        X = _points(local, 20, seed=5)
        np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
        server.close()  # the model node goes away ...
        box = {}

        def restart():
            time.sleep(1.5)  # ... and comes back a while later
            box["server"] = ros_env.SpinThread(ModelNode(context=ctx, namespace="/m3"))

        t = threading.Thread(target=restart)
        t.start()
        t0 = time.monotonic()
        for seed in range(3):  # a sequence of batches across the restart
            X = _points(local, 20, seed=seed)
            np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
        assert time.monotonic() - t0 < 9.0
        t.join()
        assert remote.n_retries >= 1
        box["server"].close()
    finally:
        remote.close()


def test_model_node_gone_raises_clear_error_without_hanging(ctx):
    server = ros_env.SpinThread(ModelNode(context=ctx, namespace="/m4"))
    remote = RosModelPlant("peaks", context=ctx, namespaces=["/m4"], timeout=0.5, retries=2)
    try:
        assert remote.evaluate(np.array([[0.0, 20.0]]))[0, 0] == 0.0
        server.close()
        t0 = time.monotonic()
        with pytest.raises(ModelServiceError, match=r"/m4/evaluate_model.*"):
            remote.evaluate(np.array([[0.0, 20.0]]))
        assert time.monotonic() - t0 < 4.0
    finally:
        remote.close()


def test_a_gone_model_node_costs_no_timeout_when_another_is_ready(ctx):
    """Two model nodes, one gone before the batch: its part goes to the other at once
    (no timeout, no retry), with the same numbers."""
    local = get_plant("peaks")
    live = ros_env.SpinThread(ModelNode(context=ctx, namespace="/m8"))
    gone = ros_env.SpinThread(ModelNode(context=ctx, namespace="/m9"))
    remote = RosModelPlant("peaks", context=ctx, namespaces=["/m8", "/m9"], timeout=5.0, retries=2)
    try:
        X = _points(local, 40, seed=11)
        assert remote.wait_for_service(5.0)
        np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
        gone.close()
        deadline = time.monotonic() + 5.0
        while remote.clients[1].service_is_ready() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not remote.clients[1].service_is_ready()
        before, t0 = live.node.n_requests, time.monotonic()
        np.testing.assert_array_equal(remote.evaluate(X), local.evaluate(X))
        assert time.monotonic() - t0 < 2.0 and remote.n_retries == 0
        assert live.node.n_requests == before + 2  # both parts
    finally:
        remote.close()
        live.close()


def test_optimizer_node_run_case_matches_in_process(ctx, model_nodes):
    from tilt_optimizer.ros.optimizer_node import OptimizerNode
    from runs import run as run_case

    opts = {"generations": 3, "particles": 4, "baselines": False, "figures": False, "write": False}
    expected = run_case("peaks20", seed=7, **opts)

    from rclpy.parameter import Parameter

    opt = OptimizerNode(context=ctx, parameter_overrides=[
        Parameter("model_namespaces", value=["/m1", "/m2"]), Parameter("model_timeout", value=5.0)])
    client_node = Node("test_run_case_client", context=ctx)
    progress, results, configs = [], [], []
    client_node.create_subscription(RunConfig, "run_config", configs.append, 10)
    client_node.create_subscription(OptimizerProgress, "optimizer_progress", progress.append, 100)
    client_node.create_subscription(RunResult, "run_result", results.append, 10)
    client = client_node.create_client(RunCase, "run_case")
    # one single-threaded executor for both: the blocked run_case callback must not
    # starve the model client (it has its own spin thread)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(opt)
    ex.add_node(client_node)
    try:
        req = RunCase.Request(case_name="peaks20", seed=7, options_json=json.dumps(opts))
        resp = ros_env.call(ex, client, req, timeout=30.0)
        assert resp.success, resp.error
        report = json.loads(resp.report_json)
        assert report["optimized"]["mse"] == pytest.approx(expected["optimized"]["mse"], rel=1e-12)
        assert report["optimized"]["pattern"] == expected["optimized"]["pattern"]
        assert ros_env.spin_until(ex, lambda: len(progress) >= 3 and results, timeout=5.0)
        assert [p.generation for p in progress][-3:] == [1, 2, 3]
        assert progress[-1].rows == 40 and progress[-1].cols == 2
        assert results[-1].success
        assert ros_env.spin_until(ex, lambda: configs, timeout=5.0)
        cfg = json.loads(configs[-1].json)
        assert cfg["case"] == "peaks20" and cfg["model_plant"] == "peaks"
        assert cfg["model_services"] == ["/m1/evaluate_model", "/m2/evaluate_model"]
        bad = ros_env.call(ex, client, RunCase.Request(case_name="nope", seed=1), timeout=10.0)
        assert not bad.success and "unknown case 'nope'" in bad.error
        # a request never makes the node import a module
        import sys as _sys

        bad = ros_env.call(ex, client, RunCase.Request(case_name="json.tool:main", seed=1), timeout=10.0)
        assert not bad.success and "only registered cases" in bad.error
        assert "json.tool" not in _sys.modules
        bad = ros_env.call(ex, client, RunCase.Request(case_name="peaks20", options_json='{"colour": 1}'))
        assert not bad.success and "unknown option" in bad.error
    finally:
        ex.shutdown()
        opt.destroy_node()
        client_node.destroy_node()
