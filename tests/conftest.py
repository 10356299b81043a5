"""Shared test setup.

DDS must never leave the machine: the variables are set here, before any test module
can start rclpy (each ROS test module also picks its own ROS_DOMAIN_ID).
Where the setup installed ROS (scripts/test.sh sets TILT_REQUIRE_ROS=1), a missing rclpy
is an error, not a reason to skip.
"""
import os
import sys
from pathlib import Path

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
import ros_env  # noqa: E402  (tests/ is on sys.path: pytest puts a conftest's folder there)

# the process's default domain, the first of its block (each pytest-xdist worker has a
# block of its own, so two workers never share a domain). A ROS test module's import-time
# ros_env.setup(__name__) then sets its own domain of the block: a test that picks none
# runs on whichever of the block's domains the environment holds, never another worker's.
if "PYTEST_XDIST_WORKER" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = str(ros_env.default_domain())
else:
    os.environ.setdefault("ROS_DOMAIN_ID", str(ros_env.default_domain()))
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("ROS_LOG_DIR", str(Path(__file__).resolve().parent.parent / "build" / "ros_log"))

if os.environ.get("TILT_REQUIRE_ROS") == "1":
    try:
        import rclpy  # noqa: F401
    except ImportError as exc:  # pragma: no cover - a broken setup
        raise RuntimeError(f"TILT_REQUIRE_ROS=1 but rclpy does not import: {exc}") from exc

# Let the tests run from a source checkout without installing the packages.
_REPO = Path(__file__).resolve().parent.parent
for pkg in ("tilt_model", "tilt_surrogate", "tilt_optimizer", "tilt_msgs_py"):
    p = str(_REPO / "src" / pkg)
    if p not in sys.path:
        sys.path.insert(0, p)

#: the modules that take longest (pytest --durations on a 2-core machine), longest first:
#: run first, so that pytest-xdist's workers (scripts/test.sh runs one per core, a module
#: to a worker) do not end with one of them still running alone
SLOW_MODULES = ("test_xv15_studies", "test_xv15_controls", "test_cli_defects", "test_loop_launch",
                "test_launch_signals", "test_pattern_run", "test_launcher", "test_loop_core", "test_resume")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(SLOW_MODULES)}
    items.sort(key=lambda item: rank.get(item.path.stem, len(rank)))
