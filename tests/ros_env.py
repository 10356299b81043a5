"""Helpers for the ROS tests: environment, in-process context, spinning with a deadline.

Every ROS test module calls ``ros_env.setup(__name__)`` (or uses :func:`ros_context`)
before ``rclpy.init``: discovery stays on this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
and each module gets its own ROS_DOMAIN_ID, so test modules (and parallel CI jobs on
other domains) never see each other's nodes; under pytest-xdist each worker has a block
of domains of its own (:func:`domain_block`). CI runs these tests inside a loopback-only
network namespace (``unshare -n`` + ``ip link set lo up``).
"""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
import zlib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: fixed places (within a worker's block, below) for the known ROS test modules; any other
#: module hashes into the rest of the block
DOMAINS = {
    "test_ros_model_node": 1,
    "test_ros_surrogate_node": 2,
    "test_ros_optimizer": 3,
    "test_msgs_py": 4,
}
#: the ROS_DOMAIN_IDs the tests use, 10..99 (ROS's portable range is 0..101)
FIRST_DOMAIN, LAST_DOMAIN = 10, 99


def domain_block() -> tuple[int, int]:
    """(first domain, number of domains) of this test process: all of 10..99, or, under
    pytest-xdist (``scripts/test.sh`` runs one worker per core, 4 at most), a block of its
    own per worker, so that modules running at the same time on different workers can never
    share a domain. The block's first domain is the process's default (conftest.py).

    A worker that xdist starts in place of a crashed one (``gw{count}`` on) would have no
    block of its own: it is refused (scripts/test.sh runs ``--max-worker-restart 0``)."""
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    if index >= count:
        raise RuntimeError(f"pytest-xdist worker {worker} of {count} has no block of ROS domains of its own "
                           "(a worker restarted after a crash? run with --max-worker-restart 0)")
    size = (LAST_DOMAIN - FIRST_DOMAIN + 1) // max(count, 1)
    if size < 2 * len(DOMAINS):
        raise RuntimeError(f"too many pytest-xdist workers ({count}) for the ROS test domains")
    start = FIRST_DOMAIN + index * size
    return start, size


def add_src_paths() -> None:
    """Make the in-tree packages importable when they are not installed."""
    for pkg in ("tilt_model", "tilt_msgs_py", "tilt_optimizer", "tilt_surrogate"):
        p = str(REPO / "src" / pkg)
        if p not in sys.path:
            sys.path.append(p)


def default_domain() -> int:
    """The ROS_DOMAIN_ID of a test that picks none (conftest.py sets it)."""
    return domain_block()[0]


def domain_id(module_name: str) -> int:
    """The ROS_DOMAIN_ID of test module ``module_name``, inside this process's block."""
    start, size = domain_block()
    base = module_name.rsplit(".", 1)[-1]
    if base in DOMAINS:
        return start + DOMAINS[base]
    free = size - len(DOMAINS) - 1
    return start + len(DOMAINS) + 1 + zlib.crc32(base.encode()) % free


def setup(module_name: str) -> int:
    """Set the ROS environment for ``module_name``; returns its ROS_DOMAIN_ID."""
    add_src_paths()
    dom = domain_id(module_name)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(dom)
    os.environ.setdefault("ROS_LOG_DIR", os.path.join(tempfile.gettempdir(), "tilt_ros_test_logs"))
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return dom


@contextlib.contextmanager
def ros_context(module_name: str):
    """An initialized rclpy Context on the module's domain, shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    dom = setup(module_name)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=dom)
    try:
        yield ctx
    finally:
        with contextlib.suppress(Exception):
            rclpy.shutdown(context=ctx)


def call(executor, client, request, timeout: float = 10.0):
    """Call a service through ``executor`` and return the response (fails after ``timeout``)."""
    if not client.wait_for_service(timeout_sec=timeout):
        raise TimeoutError(f"service {client.srv_name} not available after {timeout} s")
    fut = client.call_async(request)
    executor.spin_until_future_complete(fut, timeout_sec=timeout)
    if not fut.done():
        raise TimeoutError(f"no answer from {client.srv_name} within {timeout} s")
    return fut.result()


def spin_until(executor, predicate, timeout: float = 10.0, step: float = 0.05) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` passes."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return bool(predicate())


class SpinThread:
    """Spin one node in its own executor and daemon thread; ``close()`` stops and destroys it."""

    def __init__(self, node, executor=None):
        import threading

        from rclpy.executors import SingleThreadedExecutor

        self.node = node
        self.executor = executor or SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        try:
            while not self._stop and self.node.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - context shut down
            pass

    def close(self):
        self._stop = True
        self.thread.join(timeout=5.0)
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=1.0)
        with contextlib.suppress(Exception):
            self.node.destroy_node()


def importorskip(module: str):
    """``pytest.importorskip`` unless TILT_REQUIRE_ROS=1 (set where the setup installed ROS):
    then a missing module (e.g. tilt_interfaces not built) is an error, not a skip."""
    import importlib

    import pytest

    if os.environ.get("TILT_REQUIRE_ROS") == "1":
        return importlib.import_module(module)
    return pytest.importorskip(module)


def child_env(domain: int, marker: str = "") -> dict:
    """The environment of a child process of a ROS test: the in-tree packages first on
    PYTHONPATH, the test's ROS_DOMAIN_ID, and ``marker`` (inherited by every process the
    child starts, so :func:`marked_pids` finds them all)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(REPO / "src" / p) for p in ("tilt_model", "tilt_surrogate", "tilt_optimizer", "tilt_msgs_py")]
        + [env.get("PYTHONPATH", "")])
    env["ROS_DOMAIN_ID"] = str(domain)
    env["TILT_TEST_MARKER"] = marker
    return env


def marked_pids(marker: str) -> list[int]:
    """Pids of the live (not zombie) processes that carry ``marker`` in their environment."""
    found = []
    needle = f"TILT_TEST_MARKER={marker}".encode()
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            if needle in (p / "environ").read_bytes() and b"Z" not in (p / "stat").read_bytes().split(b")")[-1][:3]:
                found.append(int(p.name))
        except OSError:
            pass
    return found


def signal_stops_every_process(proc, marker: str, sig, log: Path, ready: str, *, ready_s: float = 60.0,
                               settle_s: float = 0.5) -> None:
    """Wait until ``ready`` is in the ``log`` of ``proc`` (a launcher), check that it and its
    three nodes run, send ``sig`` and assert that nothing carrying ``marker`` is left."""
    deadline = time.monotonic() + ready_s
    while ready not in log.read_text():
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() < deadline, f"{ready!r} not seen within {ready_s:.0f} s"
        time.sleep(0.1)
    time.sleep(settle_s)  # the run is going
    assert len(marked_pids(marker)) >= 4  # the launcher and its three nodes
    proc.send_signal(sig)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 15
    while marked_pids(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = marked_pids(marker)
    assert left == [], f"processes left behind after {sig.name}: {left}"
    assert proc.returncode != 0
