"""Issue 13's ROS defects, each as found from outside: network files that froze the surrogate
node, case names the model node refused, a byte-array parameter, unanswered calls in a burst,
answers far outside the training domain, a second Ctrl-C, an empty discovery range, launch
arguments and .srv comments out of date; and the nodes' shared column helper (issue 14)."""
import ast
import importlib.util
import json
import os
import re
import subprocess
import sys
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")

import numpy as np  # noqa: E402

import ros_env  # noqa: E402

ros_env.importorskip("tilt_interfaces")

ros_env.setup(__name__)

from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from tilt_interfaces.srv import EvaluateModel, PredictForward, SolveInverse  # noqa: E402

from tilt_model import get_plant  # noqa: E402
from tilt_model.model_node import ModelNode, resolve_plant  # noqa: E402
from tilt_msgs_py import conversions as cv  # noqa: E402
from tilt_msgs_py.ros_setup import NodeConfigError  # noqa: E402
from tilt_surrogate import surrogate_node as sn  # noqa: E402
from tilt_surrogate.inverse import solve_inverse  # noqa: E402
from tilt_surrogate.rbf import RBFNetwork  # noqa: E402

REPO = ros_env.REPO


def _fit(name, n, seed):
    plant = get_plant(name)
    X = np.random.default_rng(seed).uniform(plant.bounds[:, 0], plant.bounds[:, 1], size=(n, plant.input_dim))
    return RBFNetwork(spread=0.3).fit(X, plant.evaluate(X), bounds=plant.bounds, input_names=plant.input_names,
                                      output_names=plant.output_names)


@pytest.fixture(scope="module")
def nets(tmp_path_factory):
    d = tmp_path_factory.mktemp("nets")
    out = {"dir": d, "a": _fit("peaks", 30, 0), "b": _fit("peaks", 40, 1), "vdp": _fit("vanderpol", 30, 2)}
    for k in ("a", "b", "vdp"):
        out[k].save(d / f"{k}.json")
    return out


@pytest.fixture(scope="module")
def ctx():
    with ros_env.ros_context(__name__) as c:
        yield c


@pytest.fixture
def surrogate(ctx, nets):
    """A surrogate node spun as ``main`` spins it (a SingleThreadedExecutor, in its own
    thread here) and a client node on the test's executor."""
    node = sn.SurrogateNode(context=ctx, parameter_overrides=[
        Parameter("network_file", value=str(nets["dir"] / "a.json"))])
    spin = ros_env.SpinThread(node)
    cn = Node("defects_client", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(cn)
    yield {"node": node, "ex": ex, "cn": cn, "predict": cn.create_client(PredictForward, "predict_forward"),
           "inverse": cn.create_client(SolveInverse, "solve_inverse")}
    ex.shutdown()
    cn.destroy_node()
    spin.close()


X_IN = np.array([[0.0, 20.0], [-0.7, 19.5], [1.2, 21.0]])


def _predict(s, X, check=True):
    resp = ros_env.call(s["ex"], s["predict"], cv.predict_request(X, ["x", "y"]), timeout=20.0)
    if check:
        assert resp.success, resp.error
    return resp


# ----------------------------------------------------------------------- item 2: network_file
def _set(node, path, timeout=10.0):
    """set_parameters in a thread: a node that blocks on the file fails the test, not hangs it."""
    out = {}
    t = threading.Thread(target=lambda: out.update(r=node.set_parameters(
        [Parameter("network_file", value=str(path))])[0]), daemon=True)
    t0 = time.monotonic()
    t.start()
    t.join(timeout)
    return out.get("r"), time.monotonic() - t0


def test_network_file_must_be_a_regular_file_of_bounded_size(surrogate, nets, tmp_path):
    node = surrogate["node"]
    before = cv.predict_response_to_arrays(_predict(surrogate, X_IN))[0]
    fifo = tmp_path / "net.fifo"
    os.mkfifo(fifo)
    try:
        res, dt = _set(node, fifo)
        assert res is not None, "setting network_file to a FIFO blocked the node"
        assert not res.successful and "FIFO" in res.reason and dt < 5.0
    finally:  # unblock a reader stuck on the FIFO (the old node), so the test ends
        try:
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        except OSError:
            pass
    for path, needle in [("/dev/null", "character device"), (tmp_path, "folder")]:
        res, _ = _set(node, path)
        assert res is not None and not res.successful and needle in res.reason, (path, res)
    # a size cap, checked before reading; a symlink to a regular file is fine
    big = tmp_path / "big.json"
    big.write_text((nets["dir"] / "b.json").read_text() + " " * 5000)
    assert node.set_parameters([Parameter("max_file_bytes", value=4000)])[0].successful
    try:
        res, _ = _set(node, big)
        assert not res.successful and "over max_file_bytes=4000" in res.reason
        assert f"{big.stat().st_size} bytes" in res.reason
    finally:
        node.set_parameters([Parameter("max_file_bytes", value=sn.MAX_FILE_BYTES)])
    # after every refusal the first network still serves, unchanged
    np.testing.assert_array_equal(cv.predict_response_to_arrays(_predict(surrogate, X_IN))[0], before)
    assert node.get_parameter("network_file").value.endswith("a.json")
    link = tmp_path / "link.json"
    link.symlink_to(nets["dir"] / "b.json")
    res, _ = _set(node, link)
    assert res.successful, res.reason
    np.testing.assert_array_equal(cv.predict_response_to_arrays(_predict(surrogate, X_IN))[0],
                                  nets["b"].predict(X_IN))


def _slow_reads(monkeypatch, seconds=2.0):
    real = sn.read_network_file
    started = threading.Event()

    def slow(path, max_bytes):
        started.set()
        time.sleep(seconds)
        return real(path, max_bytes)

    monkeypatch.setattr(sn, "read_network_file", slow)
    return started


def _set_via_service(s, path):
    pc = s["cn"].create_client(SetParameters, "/surrogate_node/set_parameters")
    assert pc.wait_for_service(timeout_sec=10.0)
    req = SetParameters.Request(parameters=[Parameter("network_file", value=str(path)).to_parameter_msg()])
    return pc.call_async(req)


def test_services_answer_while_a_network_loads(surrogate, nets, monkeypatch):
    """A file that takes longer than load_wait_s (0.5 s) to read is read in the background:
    the parameter change is answered at once, predict_forward goes on with the network in
    service (on the single-threaded executor main uses), and the new one serves once whole."""
    started = _slow_reads(monkeypatch)
    t0 = time.monotonic()
    fut = _set_via_service(surrogate, nets["dir"] / "b.json")
    assert ros_env.spin_until(surrogate["ex"], fut.done, timeout=10.0)
    assert fut.result().results[0].successful, fut.result().results[0].reason
    assert started.is_set() and time.monotonic() - t0 < 1.9  # answered before the read ended
    resp = _predict(surrogate, X_IN)  # while the load sleeps
    np.testing.assert_array_equal(cv.predict_response_to_arrays(resp)[0], nets["a"].predict(X_IN))
    assert ros_env.spin_until(surrogate["ex"], lambda: surrogate["node"].network_file.endswith("b.json"), 10.0)
    np.testing.assert_array_equal(cv.predict_response_to_arrays(_predict(surrogate, X_IN))[0],
                                  nets["b"].predict(X_IN))


def test_a_late_failing_load_keeps_the_network_and_puts_the_parameter_back(surrogate, nets, monkeypatch,
                                                                            tmp_path):
    bad = tmp_path / "corrupt.json"
    bad.write_text('{"format": "tilt-rbf-network", "version": 1, "inputs": [')
    _slow_reads(monkeypatch, 1.5)
    node = surrogate["node"]
    fut = _set_via_service(surrogate, bad)
    assert ros_env.spin_until(surrogate["ex"], fut.done, timeout=10.0)
    assert fut.result().results[0].successful  # accepted: the read outlived load_wait_s
    assert ros_env.spin_until(surrogate["ex"], lambda: node.load_error != "", timeout=10.0)
    assert "truncated or not JSON" in node.load_error
    assert ros_env.spin_until(surrogate["ex"], lambda: node.get_parameter("network_file").value.endswith(
        "a.json"), timeout=10.0)
    np.testing.assert_array_equal(cv.predict_response_to_arrays(_predict(surrogate, X_IN))[0],
                                  nets["a"].predict(X_IN))


def test_a_late_failing_load_on_a_node_with_no_network_puts_the_parameter_back_to_none(ctx, monkeypatch,
                                                                                     tmp_path):
    """Session 10: with no network served before, a late failing load left network_file
    naming the broken file while nothing served; it goes back to "" (no network)."""
    bad = tmp_path / "corrupt.json"
    bad.write_text('{"format": "tilt-rbf-network", "version": 1, "inputs": [')
    _slow_reads(monkeypatch, 1.0)
    node = sn.SurrogateNode(context=ctx, namespace="/no_net")
    spin = ros_env.SpinThread(node)
    try:
        assert node.network is None and node.get_parameter("network_file").value == ""
        res, _ = _set(node, bad)
        assert res is not None and res.successful  # accepted: the read outlived load_wait_s
        end = time.monotonic() + 10.0
        while (node.load_error == "" or node.get_parameter("network_file").value) and time.monotonic() < end:
            time.sleep(0.05)
        assert "truncated or not JSON" in node.load_error
        assert node.get_parameter("network_file").value == "" and node.network is None
    finally:
        spin.close()


def test_a_refused_change_keeps_a_late_load_and_a_refused_set_changes_nothing(surrogate, nets, monkeypatch):
    """Session 8, from outside: a refused network_file change (here a missing file) made
    while an accepted one is still being read used to drop that load silently (parameter b,
    network a, forever); an atomic set with a bad max_batch used to load its network anyway;
    load_wait_s = inf was accepted and crashed the next change (a timeout past time_t)."""
    node = surrogate["node"]
    real = sn.read_network_file

    def slow_b(path, max_bytes):
        if str(path).endswith("b.json"):
            time.sleep(1.5)
        return real(path, max_bytes)

    monkeypatch.setattr(sn, "read_network_file", slow_b)
    fut = _set_via_service(surrogate, nets["dir"] / "b.json")
    assert ros_env.spin_until(surrogate["ex"], fut.done, timeout=10.0)
    assert fut.result().results[0].successful  # accepted, still being read
    res, _ = _set(node, nets["dir"] / "missing.json")
    assert res is not None and not res.successful
    assert ros_env.spin_until(surrogate["ex"], lambda: node.network_file.endswith("b.json"), timeout=10.0)
    assert node.get_parameter("network_file").value.endswith("b.json")
    np.testing.assert_array_equal(cv.predict_response_to_arrays(_predict(surrogate, X_IN))[0],
                                  nets["b"].predict(X_IN))
    res = node.set_parameters_atomically([Parameter("network_file", value=str(nets["dir"] / "a.json")),
                                          Parameter("max_batch", value=-3)])
    assert not res.successful and "max_batch must be at least 1" in res.reason
    assert node.network_file.endswith("b.json") and node.get_parameter("max_batch").value == 100_000
    for bad in (float("inf"), float("nan"), 1e12, -1.0):
        res = node.set_parameters([Parameter("load_wait_s", value=bad)])[0]
        assert not res.successful and "load_wait_s must be within 0..600 s" in res.reason
    res, _ = _set(node, nets["dir"] / "a.json")  # back to the fixture's network
    assert res.successful and node.network_file.endswith("a.json")


def test_a_late_load_failing_after_an_earlier_late_load_finished_puts_back_what_serves(surrogate, nets,
                                                                                       monkeypatch, tmp_path):
    """b (0.7 s) is accepted late; c (corrupt, 2 s) is set at once; b finishes during c's
    wait and serves; c then fails late: network_file must go back to b (served), not to a
    (what served when c was set; found by the review of the session-8 change)."""
    node = surrogate["node"]
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text('{"format": "tilt-rbf-network", "version": 1, "inputs": [')
    real = sn.read_network_file

    def slow(path, max_bytes):
        time.sleep(0.7 if str(path).endswith("b.json") else 2.0 if "corrupt" in str(path) else 0.0)
        return real(path, max_bytes)

    monkeypatch.setattr(sn, "read_network_file", slow)
    for path in (nets["dir"] / "b.json", corrupt):
        res, _ = _set(node, path)
        assert res is not None and res.successful  # both accepted, read in the background
    end = time.monotonic() + 10.0
    while node.load_error == "" and time.monotonic() < end:
        time.sleep(0.05)
    assert "truncated or not JSON" in node.load_error
    end = time.monotonic() + 5.0  # the revert runs in a one-shot timer
    while node.get_parameter("network_file").value != node.network_file and time.monotonic() < end:
        time.sleep(0.05)
    assert node.get_parameter("network_file").value == node.network_file
    assert node.network_file.endswith("b.json")


def test_limits_set_with_network_file_apply_to_its_load(surrogate, nets, tmp_path):
    """Session 9: an atomic set of max_file_bytes with network_file read the file under the
    old limit (the new one is in effect only once the set is accepted)."""
    node = surrogate["node"]
    big = tmp_path / "big.json"
    big.write_text((nets["dir"] / "b.json").read_text() + " " * 5000)
    res = node.set_parameters_atomically([Parameter("network_file", value=str(big)),
                                          Parameter("max_file_bytes", value=4000)])
    assert not res.successful and "over max_file_bytes=4000" in res.reason
    assert node.network_file.endswith("a.json") and node.get_parameter("max_file_bytes").value == sn.MAX_FILE_BYTES
    # the other way round: a limit raised in the same set lets the file in
    assert node.set_parameters([Parameter("max_file_bytes", value=4000)])[0].successful
    try:
        res = node.set_parameters_atomically([Parameter("max_file_bytes", value=big.stat().st_size),
                                              Parameter("network_file", value=str(big))])
        assert res.successful, res.reason
        assert node.network_file == str(big)
    finally:
        node.set_parameters_atomically([Parameter("max_file_bytes", value=sn.MAX_FILE_BYTES),
                                        Parameter("network_file", value=str(nets["dir"] / "a.json"))])


@pytest.mark.parametrize("name, value", [("load_wait_s", float("inf")), ("max_batch", 0)])
def test_surrogate_start_up_values_that_cannot_work_are_refused(ctx, name, value):
    with pytest.raises(NodeConfigError, match=f"{name} must be"):
        sn.SurrogateNode(context=ctx, node_name="surrogate_bad", parameter_overrides=[Parameter(name, value=value)])


# ----------------------------------------------------------------------- item 22: domain
def test_predict_forward_refuses_rows_outside_the_training_domain(surrogate):
    X = np.array([[0.0, 20.0], [0.0, 1e6], [-500.0, 20.0], [1e308, 20.0], [2.0, 22.0]])
    resp = _predict(surrogate, X, check=False)
    assert not resp.success
    assert "input 'y' of point 1 is 1e+06, outside the network's training domain [18, 22]" in resp.error
    assert "3 of 5 point(s) out of domain (rows 1, 2, 3)" in resp.error
    node = surrogate["node"]
    assert node.set_parameters([Parameter("check_bounds", value=False)])[0].successful
    try:
        assert _predict(surrogate, X, check=False).success  # extrapolation, when asked for
    finally:
        node.set_parameters([Parameter("check_bounds", value=True)])


def test_inverse_refuses_a_state_outside_the_domain_and_delegates_its_checks(surrogate, nets):
    node = surrogate["node"]
    assert node.set_parameters([Parameter("network_file", value=str(nets["dir"] / "vdp.json"))])[0].successful
    far = ros_env.call(surrogate["ex"], surrogate["inverse"],
                       cv.solve_inverse_request(["x1"], [[500.0]], ["x1_dot"], [[0.1]], ["x2"]))
    assert not far.success and "state 'x1' of point 0 is 500, outside the network's training domain" in far.error
    wide = ros_env.call(surrogate["ex"], surrogate["inverse"],  # the free input's range too (session 8)
                        cv.solve_inverse_request(["x1"], [[0.5]], ["x1_dot"], [[0.1]], ["x2"],
                                                 lower=[-100.0], upper=[100.0]))
    assert not wide.success and "reach outside the network's training domain: x2 [-100, 100]" in wide.error
    # SurrogateNode.solve leaves the checks to solve_inverse: its answer is the core's error
    for args in [(["q"], ["x1_dot"], ["x2"]), (["x1"], ["nope"], ["x2"]), (["x1"], ["x1_dot"], ["x1"])]:
        state_names, wanted_names, free = args
        with pytest.raises(ValueError) as core_err:
            solve_inverse(nets["vdp"], [[0.5]], [[0.1]], state_names=state_names, wanted_names=wanted_names,
                          free_inputs=free)
        resp = ros_env.call(surrogate["ex"], surrogate["inverse"],
                            cv.solve_inverse_request(state_names, [[0.5]], wanted_names, [[0.1]], free))
        assert not resp.success and resp.error == str(core_err.value), args


# ----------------------------------------------------------------------- item 23: bursts
def test_a_burst_of_calls_is_answered_in_full(surrogate):
    """ROS's default service QoS keeps 10 requests: 8 clients with 500 calls outstanding lost
    3,990 of 4,000 (measured); the node keeps ``request_queue_depth`` (4096), and a client
    with many calls outstanding keeps as many responses (``service_qos``)."""
    from rclpy.qos import QoSProfile

    deep = QoSProfile(depth=4096)  # reliable, volatile, keep last: what service_qos() gives
    clients = [surrogate["cn"].create_client(PredictForward, "predict_forward", qos_profile=deep)
               for _ in range(4)]
    for c in clients:
        assert c.wait_for_service(timeout_sec=10.0)
    req = cv.predict_request(X_IN[:1], ["x", "y"])
    futs = [c.call_async(req) for c in clients for _ in range(150)]
    end = time.monotonic() + 90.0
    while time.monotonic() < end and not all(f.done() for f in futs):
        surrogate["ex"].spin_once(timeout_sec=0.05)
    unanswered = sum(not f.done() for f in futs)
    assert unanswered == 0, f"{unanswered} of {len(futs)} calls got no answer"
    assert all(f.result().success for f in futs)
    assert surrogate["node"].get_parameter("request_queue_depth").value == sn.REQUEST_QUEUE_DEPTH == 4096
    assert sn.service_qos().depth == 4096 and sn.service_qos().reliability == deep.reliability
    with pytest.raises(ValueError, match="at least 1"):
        sn.service_qos(0)


# ----------------------------------------------------------------------- items 9, 11: model node
@pytest.fixture
def model(ctx):
    node = ModelNode("defects_model_node", context=ctx)
    cn = Node("defects_model_client", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(cn)
    yield {"node": node, "ex": ex, "client": cn.create_client(EvaluateModel, "evaluate_model")}
    ex.shutdown()
    node.destroy_node()
    cn.destroy_node()


def test_model_node_serves_case_names(model):
    X = np.array([[0.3, 19.8], [-1.0, 21.5]])
    resp = ros_env.call(model["ex"], model["client"], cv.evaluate_request("peaks20", ["x", "y"], X))
    assert resp.success, resp.error
    np.testing.assert_array_equal(cv.response_to_arrays(resp)[0], get_plant("peaks").evaluate(X))
    # the plants parameter may name the case or its plant
    node = model["node"]
    for allowed in (["peaks20"], ["peaks"]):
        assert node.set_parameters([Parameter("plants", value=allowed)])[0].successful
        for name in ("peaks", "peaks20"):
            assert ros_env.call(model["ex"], model["client"], cv.evaluate_request(name, [], X)).success
        refused = ros_env.call(model["ex"], model["client"], cv.evaluate_request("vanderpol", [], X * 0))
        assert not refused.success and "not served by this node" in refused.error
    assert node.set_parameters([Parameter("plants", value=[])])[0].successful
    bad = ros_env.call(model["ex"], model["client"], cv.evaluate_request("peaks21", [], X))
    assert not bad.success and "unknown plant 'peaks21'" in bad.error and "peaks20" in bad.error


def test_every_case_of_the_optimizer_resolves_to_its_plant():
    from tilt_model.model_node import CASE_PLANTS
    from tilt_optimizer.experiments.cases import case_names, get_case

    for name in case_names():
        assert resolve_plant(name).name == get_case(name).plant().name, name
    assert set(CASE_PLANTS) <= set(case_names())


def test_plants_parameter_is_a_string_array(ctx):
    node = ModelNode("defects_plants_node", context=ctx)
    try:
        assert node.describe_parameter("plants").type == ParameterType.PARAMETER_STRING_ARRAY
        assert node.get_parameter("plants").value == []
        # `ros2 param set ... plants "[]"` arrives as an empty byte array; a comma string is a list
        assert node.set_parameters([Parameter("plants", value=[])])[0].successful
        assert node.get_parameter("plants").type_ == Parameter.Type.STRING_ARRAY
        assert node.set_parameters([Parameter("plants", value="peaks, vanderpol")])[0].successful
        assert node.get_parameter("plants").value == ["peaks", "vanderpol"]
        assert not node.set_parameters([Parameter("plants", value=3)])[0].successful
    finally:
        node.destroy_node()
    node = ModelNode("defects_plants_node2", context=ctx, parameter_overrides=[Parameter("plants", value="peaks")])
    try:
        assert node.allowed_plants() == ["peaks"]
        assert node.describe_parameter("plants").type == ParameterType.PARAMETER_STRING_ARRAY
    finally:
        node.destroy_node()


# ----------------------------------------------------------------------- issue 14: one helper
def test_both_nodes_reorder_columns_with_the_one_helper(surrogate, model, monkeypatch):
    calls = []
    real = cv.columns_by_name

    def counting(*a, **k):
        calls.append(k.get("what"))
        return real(*a, **k)

    monkeypatch.setattr(cv, "columns_by_name", counting)
    X = np.array([[0.3, 19.8]])
    swapped = ros_env.call(model["ex"], model["client"], cv.evaluate_request("peaks", ["y", "x"], X[:, ::-1]))
    np.testing.assert_array_equal(cv.response_to_arrays(swapped)[0], get_plant("peaks").evaluate(X))
    resp = ros_env.call(surrogate["ex"], surrogate["predict"], cv.predict_request(X[:, ::-1], ["y", "x"]))
    assert resp.success, resp.error
    assert calls == ["plant 'peaks'", "the network"]
    with pytest.raises(cv.ConversionError, match="cols=3"):
        real(np.zeros((1, 3)), [], ["x", "y"], "the network")
    with pytest.raises(cv.ConversionError, match=r"input names \['x', 'x'\] do not match"):
        real(np.zeros((1, 2)), ["x", "x"], ["x", "y"], "the network")


# ----------------------------------------------------------------------- item 12: second SIGINT
SIGINT_TWICE = """
import os, signal, sys, time
sys.path[:0] = {paths!r}
import rclpy
from rclpy.node import Node
import tilt_msgs_py.ros_setup as ros_setup

# rclpy's signal thread shuts the context down a moment after the KeyboardInterrupt:
# spin_node must let it finish before it shuts the executor down and destroys the node
# (racing it is the inferred cause of a SIGSEGV seen once in CI). Say what the context
# was when the clean-up began.
make_executor = ros_setup.make_executor
def watched_executor(*args, **kwargs):
    executor = make_executor(*args, **kwargs)
    def shutdown(self, *a, **k):
        print("clean-up", "valid" if rclpy.ok() else "down", flush=True)
        return executor.shutdown(*a, **k)
    # a stand-in with the executor's type name (ros_setup.spin tells an EventsExecutor by
    # its name; the C++ one's attributes cannot be replaced)
    watched = type(type(executor).__name__, (), dict(shutdown=shutdown,
                                                     __getattr__=lambda self, name: getattr(executor, name)))
    return watched()
ros_setup.make_executor = watched_executor

class Twice(Node):
    def __init__(self):
        super().__init__("sigint_twice")
        self.create_timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))  # the first Ctrl-C

    def destroy_node(self):
        os.kill(os.getpid(), signal.SIGINT)  # the second one, while the node is cleaned up
        time.sleep(0.5)
        print("destroyed", flush=True)
        return super().destroy_node()

ros_setup.spin_node(Twice)
print("clean exit", flush=True)
"""


@pytest.mark.parametrize("executor", ["single", "events"])
def test_second_sigint_during_clean_up_prints_no_traceback(tmp_path, executor):
    # spin_node on either executor (TILT_ROS_EXECUTOR): a Ctrl-C ends the spin, cleanly
    script = tmp_path / "twice.py"
    script.write_text(SIGINT_TWICE.format(paths=[str(REPO / "src" / p) for p in ("tilt_msgs_py", "tilt_model")]))
    # (-X faulthandler: a native crash prints where it happened)
    r = subprocess.run([sys.executable, "-X", "faulthandler", str(script)], capture_output=True, text=True,
                       timeout=60, env={**os.environ, "TILT_ROS_EXECUTOR": executor})
    assert "Traceback" not in r.stderr and "KeyboardInterrupt" not in r.stderr, r.stderr[-2000:]
    # (Fast DDS writes its own transport errors to stdout where /dev/shm is small: not ours)
    ours = " ".join(line for line in r.stdout.splitlines() if "RTPS_" not in line).split()
    assert r.returncode == 0 and ours == ["clean-up", "down", "destroyed", "clean", "exit"], \
        (r.returncode, r.stdout, r.stderr[-2000:])


def test_the_executor_is_chosen_by_name_or_environment(ctx, monkeypatch):
    from rclpy.executors import SingleThreadedExecutor

    from tilt_msgs_py.ros_setup import make_executor

    monkeypatch.delenv("TILT_ROS_EXECUTOR", raising=False)
    assert isinstance(make_executor(context=ctx), SingleThreadedExecutor)
    monkeypatch.setenv("TILT_ROS_EXECUTOR", "events")
    ex = make_executor(context=ctx)
    assert type(ex).__name__ == "EventsExecutor"
    ex.shutdown()
    monkeypatch.setenv("TILT_ROS_EXECUTOR", "fast")
    with pytest.raises(ValueError, match="unknown executor 'fast'"):
        make_executor(context=ctx)


# ----------------------------------------------------------------------- item 18: empty range
def test_empty_discovery_range_is_treated_as_unset(monkeypatch):
    from tilt_msgs_py.ros_setup import localhost_default

    for empty in ("", "  "):
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", empty)
        assert localhost_default() == "LOCALHOST"
        assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    assert localhost_default() == "SUBNET"
    # nodes, launcher and launch file take the range from localhost_default, nowhere else
    readers = []
    for f in list((REPO / "src").rglob("*.py")):
        if f.name != "ros_setup.py" and re.search(r"environ(\.get\(|\.setdefault\(|\[)\s*[\"']ROS_AUTOMATIC",
                                                  f.read_text(encoding="utf-8")):
            readers.append(str(f.relative_to(REPO)))
    assert not readers, f"reading ROS_AUTOMATIC_DISCOVERY_RANGE without localhost_default: {readers}"


# ----------------------------------------------------------------------- item 10: launch args
def _launch_module():
    path = REPO / "src" / "tilt_optimizer" / "launch" / "suite.launch.py"
    spec = importlib.util.spec_from_file_location("suite_launch", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # no launch import at module level
    return mod, path


def test_launch_file_declares_every_argument_a_user_sets(ctx):
    mod, path = _launch_module()
    declared = [name for name, _, _ in mod.ARGUMENTS]
    assert {"network_file", "model_namespaces", "plants", "out_dir", "model_timeout", "namespace"} <= set(declared)
    documented = set(re.findall(r"\b([a-z_]+):=", mod.__doc__))
    assert documented <= set(declared), documented - set(declared)
    used = {node.args[0].value for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "LaunchConfiguration"
            and node.args and isinstance(node.args[0], ast.Constant)}
    assert used <= set(declared)
    defaults = {name: default for name, default, _ in mod.ARGUMENTS}
    s = mod.node_settings(defaults)
    assert s["model_namespaces"] == [""] and s["model"] == {} and s["surrogate"] == {} and s["namespace"] == ""
    s = mod.node_settings(dict(defaults, model_namespaces="['/m1', /m2, '/m1']", plants="[peaks20]",
                               network_file="n.json", model_timeout="12"))
    assert s["model_namespaces"] == ["/m1", "/m2"] and s["optimizer"]["model_namespaces"] == ["/m1", "/m2"]
    assert s["model"] == {"plants": ["peaks20"]} and s["surrogate"] == {"network_file": "n.json"}
    assert s["optimizer"]["model_timeout"] == 12.0
    with pytest.raises(ValueError, match="model_timeout must be a number"):
        mod.node_settings(dict(defaults, model_timeout="soon"))
    # the nodes know every parameter the launch file gives them
    model = ModelNode("defects_launch_model", context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in mod.node_settings(dict(defaults, plants="['peaks']"))["model"].items()])
    try:
        assert model.allowed_plants() == ["peaks"]
    finally:
        model.destroy_node()
    opt_src = "".join(f.read_text() for f in (REPO / "src" / "tilt_optimizer" / "tilt_optimizer").rglob("*node*.py"))
    for key in s["optimizer"]:
        assert re.search(rf"declare_parameter\(\s*\"{key}\"", opt_src), key
    assert "network_file" in sn.SurrogateNode.__init__.__code__.co_consts


# ----------------------------------------------------------------------- item 14: srv comments
def _run_options() -> set[str]:
    for f in (REPO / "src" / "tilt_optimizer" / "tilt_optimizer").rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "RUN_OPTIONS" for t in node.targets):
                return set(ast.literal_eval(node.value))
    raise AssertionError("RUN_OPTIONS not found in tilt_optimizer")


def test_srv_comments_name_what_exists():
    from tilt_model import plant_names
    from tilt_optimizer.experiments.cases import case_names

    names = set(case_names()) | set(plant_names())
    srv = REPO / "src" / "tilt_interfaces" / "srv"
    run_case = (srv / "RunCase.srv").read_text()
    line = next(x for x in run_case.splitlines() if x.startswith("string case_name"))
    examples = re.findall(r'"([^"]+)"', line)
    assert examples and set(examples) <= set(case_names()), examples
    line = next(x for x in run_case.splitlines() if x.startswith("string options_json"))
    options = json.loads(re.search(r"(\{.*?\})", line).group(1))
    assert options and set(options) <= _run_options(), options
    keys = next(x for x in run_case.splitlines() if "# keys:" in x).split("# keys:")[1]
    assert {k.strip() for k in keys.split(",")} == _run_options()
    line = next(x for x in (srv / "EvaluateModel.srv").read_text().splitlines() if x.startswith("string plant "))
    examples = re.findall(r'"([^"]+)"', line)
    assert examples and set(examples) <= names, examples
