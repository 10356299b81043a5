"""Rules every source file keeps: DDS on localhost before rclpy starts, no pickle."""
import re
from pathlib import Path

SRC = Path(__file__).resolve().parent.parent / "src"


def _py_files():
    return [p for p in SRC.rglob("*.py") if "build" not in p.parts]


def test_every_rclpy_init_keeps_dds_on_localhost():
    offenders = []
    for p in _py_files():
        text = p.read_text()
        if re.search(r"rclpy\.init\(", text) and "localhost_default()" not in text:
            offenders.append(str(p.relative_to(SRC)))
    assert not offenders, f"rclpy.init without tilt_msgs_py.ros_setup.localhost_default(): {offenders}"


def test_localhost_default_keeps_a_users_choice(monkeypatch):
    from tilt_msgs_py.ros_setup import localhost_default

    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    assert localhost_default() == "LOCALHOST"
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    assert localhost_default() == "SUBNET"


def test_no_pickle_anywhere():
    word = "pick" + "le"  # spelled in two parts so this file does not match its own rule
    rule = rf"^\s*(import {word}|from {word})|allow_{word}\s*=\s*True|job" + r"lib\.load"
    for p in _py_files():
        assert not re.search(rule, p.read_text(), re.M), p
