"""The model node: good and bad EvaluateModel requests, keeps serving, batches published."""
import pytest

rclpy = pytest.importorskip("rclpy")

import numpy as np  # noqa: E402

import ros_env  # noqa: E402

ros_env.importorskip("tilt_interfaces")

ros_env.setup(__name__)

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from tilt_interfaces.msg import ModelBatch  # noqa: E402
from tilt_interfaces.srv import EvaluateModel  # noqa: E402

from tilt_model import get_plant  # noqa: E402
from tilt_model.model_node import ModelNode  # noqa: E402
from tilt_msgs_py import conversions as cv  # noqa: E402


@pytest.fixture(scope="module")
def ros():
    with ros_env.ros_context(__name__) as ctx:
        node = ModelNode(context=ctx, parameter_overrides=[Parameter("max_batch", value=1000)])
        client_node = Node("test_model_client", context=ctx)
        batches = []
        client_node.create_subscription(ModelBatch, "model_batches", batches.append, 100)
        client = client_node.create_client(EvaluateModel, "evaluate_model")
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(client_node)
        yield {"ctx": ctx, "ex": ex, "client": client, "batches": batches, "node": node}
        ex.shutdown()
        node.destroy_node()
        client_node.destroy_node()


def call(ros, req):
    return ros_env.call(ros["ex"], ros["client"], req, timeout=10.0)


def test_peaks_matches_in_process_plant(ros):
    plant = get_plant("peaks")
    X = np.random.default_rng(0).uniform(plant.bounds[:, 0], plant.bounds[:, 1], size=(50, 2))
    n0 = len(ros["batches"])
    resp = call(ros, cv.evaluate_request("peaks", plant.input_names, X))
    assert resp.success, resp.error
    Y, ok, msgs, names = cv.response_to_arrays(resp)
    np.testing.assert_array_equal(Y, plant.evaluate(X))
    assert ok.all() and names == ["z"] and msgs == [""] * 50
    assert ros_env.spin_until(ros["ex"], lambda: len(ros["batches"]) > n0, timeout=5.0)
    b = cv.batch_to_arrays(ros["batches"][-1])
    assert b["plant"] == "peaks" and b["input_names"] == ["x", "y"]
    np.testing.assert_array_equal(b["inputs"], X)
    np.testing.assert_array_equal(b["outputs"], Y)


def test_columns_reordered_by_name_and_outputs_selected(ros):
    plant = get_plant("vanderpol")
    X = np.array([[0.5, -1.0], [2.0, 1.5]])
    resp = call(ros, cv.evaluate_request("vanderpol", ["x2", "x1"], X[:, ::-1], ["x2_dot"]))
    assert resp.success, resp.error
    Y, ok, _, names = cv.response_to_arrays(resp)
    assert names == ["x2_dot"]
    np.testing.assert_array_equal(Y, plant.evaluate(X)[:, 1:])


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda: cv.evaluate_request("nope", [], np.zeros((1, 2))), "unknown plant 'nope'"),
        (lambda: cv.evaluate_request("peaks", [], np.zeros((3, 3))), "cols=3"),
        (lambda: cv.evaluate_request("peaks", [], np.array([[np.nan, 20.0]])), "NaN"),
        (lambda: cv.evaluate_request("peaks", [], np.array([[0.0, 50.0]])), "outside its range"),
        (lambda: cv.evaluate_request("peaks", [], np.zeros((1001, 2)) + [0, 20]), "max_batch=1000"),
        (lambda: cv.evaluate_request("peaks", ["x", "q"], np.array([[0.0, 20.0]])), "do not match"),
        (lambda: cv.evaluate_request("peaks", [], np.array([[0.0, 20.0]]), ["w"]), "no output 'w'"),
        (lambda: cv.evaluate_request("", [], np.array([[0.0, 20.0]])), "no plant named"),
    ],
)
def test_bad_requests_refused_and_node_keeps_serving(ros, make, needle):
    resp = call(ros, make())
    assert not resp.success
    assert needle in resp.error
    good = call(ros, cv.evaluate_request("peaks", [], np.array([[0.0, 20.0]])))
    assert good.success and good.outputs[0] == 0.0


def test_malformed_sizes_refused(ros):
    req = cv.evaluate_request("peaks", [], np.zeros((2, 2)))
    req.rows = 3
    resp = call(ros, req)
    assert not resp.success and "malformed request" in resp.error


def test_plants_parameter_restricts(ros):
    node = ros["node"]
    res = node.set_parameters([Parameter("plants", value=["vanderpol"])])
    assert res[0].successful, res[0].reason
    try:
        resp = call(ros, cv.evaluate_request("peaks", [], np.array([[0.0, 20.0]])))
        assert not resp.success and "not served by this node" in resp.error
        assert call(ros, cv.evaluate_request("vanderpol", [], np.zeros((1, 2)))).success
    finally:
        node.set_parameters([Parameter("plants", value=[])])
    assert call(ros, cv.evaluate_request("peaks", [], np.array([[0.0, 20.0]]))).success


@pytest.mark.parametrize("name", ["xv15", "peaks", "xv15-early", "xv15-short-period"])
def test_serves_xv15_and_its_paper_slices(ros, name):
    from tilt_model.model_node import resolve_plant

    local = resolve_plant(name)
    X = np.random.default_rng(4).uniform(local.bounds[:, 0], local.bounds[:, 1], size=(6, local.input_dim))
    resp = call(ros, cv.evaluate_request(name, local.input_names, X))
    assert resp.success, resp.error
    Y, ok, _, names = cv.response_to_arrays(resp)
    ref = local.evaluate_batch(X)
    assert names == local.output_names
    np.testing.assert_array_equal(ok, ref.ok)
    np.testing.assert_array_equal(Y, ref.outputs)
