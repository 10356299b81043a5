"""The launcher: the three nodes as processes and in one process give the embedded numbers."""
import os
import signal
import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("tilt_interfaces")

from tilt_optimizer.app.launcher import launch  # noqa: E402
from runs import run as run_case  # noqa: E402

OPTS = {"generations": 12, "figures": False, "random_draws": 5}


@pytest.fixture(scope="module")
def embedded(tmp_path_factory):
    import ros_env

    os.environ["ROS_DOMAIN_ID"] = str(ros_env.domain_id(__name__))
    return run_case("peaks20", seed=2, generations=12, figures=False, random_draws=5,
                    out_dir=tmp_path_factory.mktemp("emb") / "run")


def test_in_process_equals_embedded(embedded, tmp_path):
    r = launch("peaks20", seed=2, in_process=True, options=OPTS, out_dir=tmp_path / "ip", quiet=True)
    assert r["optimized"]["mse"] == embedded["optimized"]["mse"]
    assert r["baselines"]["random"]["mse_mean"] == embedded["baselines"]["random"]["mse_mean"]
    assert r["launch"]["mode"] == "in-process"
    assert r["launch"]["surrogate_check"]["max_abs_diff_vs_core"] == 0.0
    assert set(embedded) - {"time_response"} <= set(r)  # the same keys as tiltrotor optimize


def test_processes_equal_embedded_and_spread_over_two_model_nodes(embedded, tmp_path):
    r = launch("peaks20", seed=2, model_nodes=2, options=OPTS, out_dir=tmp_path / "pr", quiet=True)
    assert r["launch"]["mode"] == "processes"
    ns = r["launch"]["namespace"]
    assert ns.startswith("/tilt_")  # a namespace of this launch's own (issue #13 item 4)
    assert r["launch"]["model_nodes"] == [f"{ns}/model0", f"{ns}/model1"]
    assert r["optimized"]["mse"] == embedded["optimized"]["mse"]
    assert r["launch"]["ros_domain_id"] == os.environ["ROS_DOMAIN_ID"]
    assert r["launch"]["discovery_range"] == "LOCALHOST"


def _pids_with_arg(prefix, suffix):
    """Processes with a command-line argument that starts with ``prefix`` and ends with ``suffix``."""
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as fh:
                    args = fh.read().decode(errors="replace").split("\0")
            except OSError:
                continue
            if any(a.startswith(prefix) and a.endswith(suffix) for a in args):
                pids.append(int(d))
    return pids


def test_a_lost_model_node_of_two_does_not_stop_the_run(tmp_path):
    """--model-nodes 2, one model node killed as it starts: the run goes on with the
    other, gives the embedded numbers and lists the lost node."""
    opts = {"generations": 40, "figures": False, "random_draws": 5}
    expected = run_case("peaks20", seed=3, out_dir=tmp_path / "emb", **opts)
    killed, stop = [], threading.Event()

    def killer():  # the launch runs in the main thread, as for a user
        while not killed and not stop.is_set():
            for pid in _pids_with_arg(f"__ns:=/tilt_{os.getpid()}_", "/model1"):
                os.kill(pid, signal.SIGTERM)
                killed.append(pid)
            time.sleep(0.02)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    try:
        r = launch("peaks20", seed=3, model_nodes=2, options=opts, out_dir=tmp_path / "pr", quiet=True)
    finally:
        stop.set()
        t.join(timeout=5.0)
    assert killed
    assert list(r["launch"]["lost_model_nodes"]) == ["model_node_model1"]
    assert r["optimized"]["mse"] == expected["optimized"]["mse"]


def test_unknown_case_fails_before_starting_anything():
    with pytest.raises(ValueError, match="unknown case"):
        launch("no-such-case", quiet=True)


class _SilentClient:
    """A service client whose replies never come (a reply DDS dropped)."""

    def __init__(self):
        self.sent = 0

    def call_async(self, request):
        from rclpy.task import Future

        self.sent += 1
        return Future()

    def remove_pending_request(self, future):
        pass


def test_a_result_that_came_just_before_the_deadline_is_still_taken():
    from tilt_optimizer.app.launcher import _call

    answer = object()
    asked = []

    def fallback(final):
        asked.append(final)
        return answer if final else None  # within its grace time until the deadline

    assert _call(lambda: None, _SilentClient(), object(), 0.05, "run_case", fallback=fallback) is answer
    assert asked[-1] is True


def test_an_unanswered_idempotent_call_is_sent_again_then_named_in_the_error():
    from tilt_optimizer.app.launcher import _call

    client = _SilentClient()
    with pytest.raises(TimeoutError, match=r"set network_file: no answer within 0 s \(3 attempts\)"):
        _call(lambda: None, client, object(), 0.05, "set network_file", attempts=3)
    assert client.sent == 3


def test_a_lost_run_case_reply_is_replaced_by_the_latched_run_result():
    """The optimizer publishes each run's result on the latched ``run_result`` topic; a
    launcher that subscribes after it was published still gets it, and takes it as the
    answer once the reply has not come within the grace time."""
    import json
    import time

    import ros_env
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from tilt_interfaces.msg import RunResult

    from tilt_optimizer.app.launcher import _call, _LatchedResult

    with ros_env.ros_context(__name__) as ctx:
        pub_node = Node("fake_optimizer", namespace="/latched_test", context=ctx)
        pub = pub_node.create_publisher(RunResult, "run_result", QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        report = {"case": "peaks20", "seed": 4, "optimized": {"mse": 1.5}}
        pub.publish(RunResult(success=True, error="", run_dir="/tmp/other",
                              json=json.dumps(dict(report, seed=5))))  # another run's: never taken
        pub.publish(RunResult(success=True, error="", run_dir="/tmp/x", json=json.dumps(report)))  # before anyone listens
        sub_node = Node("launcher_side", namespace="/latched_test", context=ctx)
        latched = _LatchedResult(sub_node, grace_s=0.3)
        latched.expect("peaks20", 4, "x")
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(pub_node)
        ex.add_node(sub_node)
        try:
            assert latched.response() is None
            client = _SilentClient()
            t0 = time.monotonic()
            resp = _call(lambda: ex.spin_once(timeout_sec=0.01), client, object(), 20.0, "run_case",
                         fallback=latched.response)
            assert time.monotonic() - t0 < 10.0
            assert resp.success and resp.run_dir == "/tmp/x"
            assert json.loads(resp.report_json) == report
            assert client.sent == 1
        finally:
            ex.shutdown()
            pub_node.destroy_node()
            sub_node.destroy_node()
