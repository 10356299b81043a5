"""The surrogate node's background loads in sequence (session 8 review): a late load that
finishes while a later change is read, the later one then failing late, must leave the
parameter naming what is served; and a node started with values that cannot work says so."""
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")
import numpy as np  # noqa: E402

import ros_env  # noqa: E402

ros_env.importorskip("tilt_interfaces")

ros_env.setup(__name__)

from rclpy.parameter import Parameter  # noqa: E402

from tilt_model import get_plant  # noqa: E402
from tilt_msgs_py.ros_setup import NodeConfigError  # noqa: E402
from tilt_surrogate import surrogate_node as sn  # noqa: E402
from tilt_surrogate.rbf import RBFNetwork  # noqa: E402


def _fit(n, seed):
    plant = get_plant("peaks")
    X = np.random.default_rng(seed).uniform(plant.bounds[:, 0], plant.bounds[:, 1], size=(n, plant.input_dim))
    return RBFNetwork(spread=0.3).fit(X, plant.evaluate(X), bounds=plant.bounds, input_names=plant.input_names,
                                      output_names=plant.output_names)


@pytest.fixture(scope="module")
def nets(tmp_path_factory):
    d = tmp_path_factory.mktemp("nets")
    out = {"dir": d, "a": _fit(30, 0), "b": _fit(40, 1)}
    for k in ("a", "b"):
        out[k].save(d / f"{k}.json")
    (d / "corrupt.json").write_text('{"format": "tilt-rbf-network", "version": 1, "inputs": [')
    return out


@pytest.fixture(scope="module")
def ctx():
    with ros_env.ros_context(__name__) as c:
        yield c


@pytest.fixture
def node(ctx, nets):
    n = sn.SurrogateNode(context=ctx, parameter_overrides=[
        Parameter("network_file", value=str(nets["dir"] / "a.json"))])
    spin = ros_env.SpinThread(n)
    yield n
    spin.close()


def _set_bg(node, path):
    out = {}
    t = threading.Thread(target=lambda: out.update(r=node.set_parameters(
        [Parameter("network_file", value=str(path))])[0]), daemon=True)
    t.start()
    return t, out


def _wait(pred, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def test_late_load_finishing_during_a_later_change_then_that_change_failing_late(node, nets, monkeypatch):
    """b (0.7 s) accepted late; c (corrupt, 2 s) set at once; b finishes during c's wait and is
    installed; c then fails late: network_file must be put back to b (served), not to a (the
    file served when c was set; found by the review of this change)."""
    real = sn.read_network_file

    def slow(path, max_bytes):
        time.sleep(0.7 if str(path).endswith("b.json") else 2.0 if "corrupt" in str(path) else 0.0)
        return real(path, max_bytes)

    monkeypatch.setattr(sn, "read_network_file", slow)
    t, out = _set_bg(node, nets["dir"] / "b.json")
    t.join(5)
    assert out["r"].successful
    t, out = _set_bg(node, nets["dir"] / "corrupt.json")
    t.join(5)
    assert out["r"].successful  # accepted, late
    assert _wait(lambda: node.load_error != "")
    time.sleep(0.5)  # the revert timer
    param = node.get_parameter("network_file").value
    served = node.network_file
    assert param == served, f"parameter says {param} but the node serves {served}"
    assert served.endswith("b.json") and "truncated or not JSON" in node.load_error


@pytest.mark.parametrize("name, value", [("load_wait_s", float("inf")), ("max_batch", 0)])
def test_start_up_values_that_cannot_work_are_refused(ctx, name, value):
    with pytest.raises(NodeConfigError, match=f"{name} must be"):
        sn.SurrogateNode(context=ctx, node_name="surrogate_bad", parameter_overrides=[Parameter(name, value=value)])
