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
os.environ.setdefault("ROS_DOMAIN_ID", "99")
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
