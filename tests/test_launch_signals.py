"""The launcher as a process: stopped by any signal it leaves no node behind, and two
launches on one ROS_DOMAIN_ID keep to their own namespaces (issue #13, items 3 and 4)."""
import ast
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("tilt_interfaces")

import ros_env  # noqa: E402

DOMAIN = ros_env.setup(__name__)


def _launch(args, marker, tmp_path, name):
    err = open(tmp_path / f"{name}.err", "w+")
    proc = subprocess.Popen([sys.executable, "-m", "tilt_optimizer.cli", "launch", *args],
                            env=_env(marker), cwd=tmp_path, stdout=subprocess.PIPE, stderr=err, text=True)
    return proc, err


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc (Linux)")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_to_the_launcher_stops_every_node(tmp_path, sig):
    marker = uuid.uuid4().hex
    proc, err = _launch(["peaks20", "--seed", "1", "--generations", "2000", "--no-figures",
                         "--out", str(tmp_path / "run")], marker, tmp_path, "launch")
    try:
        ros_env.signal_stops_every_process(proc, marker, sig, tmp_path / "launch.err", "all services up")
        text = (tmp_path / "launch.err").read_text()
        codes = ast.literal_eval(text.split("stopped: ", 1)[1].splitlines()[0])
        # the optimizer ended its running case and exited cleanly on the launcher's SIGINT;
        # no node needed the SIGKILL that ends the launcher's stop sequence
        assert codes["optimizer_node"] == 0, text
        assert set(codes) == {"model_node", "optimizer_node", "surrogate_node"}
        assert -signal.SIGKILL not in codes.values(), text
        assert proc.wait(timeout=30) == 128 + sig and f"stopped by {sig.name}" in text  # as a shell reports it
    finally:
        for pid in _marked(marker):
            os.kill(pid, signal.SIGKILL)
        err.close()


def test_two_launches_on_one_domain_each_get_their_own_result(tmp_path):
    from runs import run as run_case

    marker = uuid.uuid4().hex
    runs = {}
    for seed in (1, 2):
        runs[seed] = _launch(["peaks20", "--seed", str(seed), "--generations", "10", "--no-figures", "--json",
                              "--quiet", "--timeout", "120", "--out", str(tmp_path / f"run{seed}")],
                             marker, tmp_path, f"launch{seed}")
    try:
        reports = {}
        for seed, (proc, err) in runs.items():
            try:
                # the launcher's own bound: services 120 s + the run's --timeout 120 s + stopping
                out, _ = proc.communicate(timeout=300)
            except subprocess.TimeoutExpired:
                pytest.fail(f"launch seed {seed} did not end within 300 s\n{_logs(tmp_path)}")
            assert proc.returncode == 0, _logs(tmp_path)
            reports[seed] = json.loads(out)
        namespaces = {r["launch"]["namespace"] for r in reports.values()}
        assert len(namespaces) == 2
        for seed, r in reports.items():
            ref = run_case("peaks20", seed=seed, generations=10, figures=False, out_dir=tmp_path / f"emb{seed}")
            assert r["optimized"]["mse"] == ref["optimized"]["mse"]
            assert r["run_dir"] == str((tmp_path / f"run{seed}").resolve())
        assert reports[1]["optimized"]["mse"] != reports[2]["optimized"]["mse"]
    finally:
        for pid in _marked(marker):
            os.kill(pid, signal.SIGKILL)


def test_a_namespace_already_in_use_is_refused_at_once(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from tilt_optimizer.app.launcher import launch
    from tilt_optimizer.ros.optimizer_node import OptimizerNode

    ctx = Context()
    rclpy.init(context=ctx)
    node = OptimizerNode(context=ctx, namespace="/taken")
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        ex.spin_once(timeout_sec=0.2)
        t0 = time.monotonic()
        with pytest.raises(RuntimeError, match="namespace /taken is already in use by /taken/optimizer_node"):
            launch("peaks20", namespace="taken", quiet=True, out_dir=tmp_path / "x")
        assert time.monotonic() - t0 < 10
        assert not (tmp_path / "x").exists()
        with pytest.raises(ValueError, match="not a valid ROS namespace"):
            launch("peaks20", namespace="9bad/ns", quiet=True)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _logs(tmp_path) -> str:
    """Every launcher's stderr and every node's log of this test, for a failure message."""
    parts = []
    for f in sorted(tmp_path.glob("*.err")) + sorted(tmp_path.glob("build/launch_logs/*/*.log")):
        parts.append(f"--- {f.relative_to(tmp_path)}\n{f.read_text(errors='replace')[-4000:]}")
    return "\n".join(parts)


def _env(marker: str = "") -> dict:
    return ros_env.child_env(DOMAIN, marker)


def _marked(marker: str) -> list[int]:
    return ros_env.marked_pids(marker)
