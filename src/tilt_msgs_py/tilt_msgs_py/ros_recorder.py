"""The ROS-path run recorder: a small rclpy node that subscribes to the suite's topics and
writes the same MCAP record as the embedded path (same topics, types and ros2msg schemas,
through :class:`tilt_msgs_py.record.RecordWriter`), so ``tiltrotor bag`` reads either.

    python -m tilt_msgs_py.ros_recorder OUT.mcap [--topics model_batches optimizer_progress ...]
        [--ros-args -r __ns:=/suite1]

Subscribed (relative names, so a namespace applies): ``run_config`` (RunConfig),
``model_batches`` (ModelBatch), ``optimizer_progress`` (OptimizerProgress), ``network``
(NetworkDescription, transient-local), ``run_result`` (RunResult). Each is written on the
record topic ``/<name>``. The chunk is flushed after every ``optimizer_progress`` message
and at least once a second, so a killed recorder leaves a readable file. This is the only
module of tilt_msgs_py that imports rclpy.

Where ``ros2 bag`` exists, ``ros2 bag record -s mcap /run_config /model_batches
/optimizer_progress /network /run_result`` gives a file :func:`tilt_msgs_py.record.read_run`
reads as well (it has no /optimizer_state, so it cannot be resumed from).
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from .record import RecordWriter, msg_to_dict
from .ros_setup import _uninterruptible, await_signal_shutdown, localhost_default

__all__ = ["RecorderNode", "SUBSCRIBED", "main"]


def _types():
    from tilt_interfaces.msg import ModelBatch, NetworkDescription, OptimizerProgress, RunConfig, RunResult

    return {
        "run_config": (RunConfig, "tilt_interfaces/msg/RunConfig"),
        "model_batches": (ModelBatch, "tilt_interfaces/msg/ModelBatch"),
        "optimizer_progress": (OptimizerProgress, "tilt_interfaces/msg/OptimizerProgress"),
        "network": (NetworkDescription, "tilt_interfaces/msg/NetworkDescription"),
        "run_result": (RunResult, "tilt_interfaces/msg/RunResult"),
    }


SUBSCRIBED = ("run_config", "model_batches", "optimizer_progress", "network", "run_result")


class RecorderNode(Node):
    """Subscribes to the suite's topics and writes every message to ``path`` (MCAP)."""

    def __init__(self, path, *, topics=SUBSCRIBED, node_name: str = "tilt_recorder", context=None,
                 flush_period_s: float = 1.0):
        types = _types()
        unknown = [t for t in topics if t not in types]
        if unknown:  # checked before the node or the file exists
            raise ValueError(f"unknown suite topic{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}; "
                             f"known: {', '.join(types)}")
        super().__init__(node_name, context=context)
        self.path = Path(path)
        self.writer = RecordWriter(self.path)
        self.counts = {t: 0 for t in topics}
        self._dirty = False
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._subs = []
        for t in topics:
            cls, tname = types[t]
            qos = latched if t in ("network", "run_config") else reliable
            self._subs.append(self.create_subscription(cls, t, self._callback(t, tname), qos))
        self._timer = self.create_timer(flush_period_s, self._periodic_flush)

    def _callback(self, topic: str, type_name: str):
        record_topic = "/" + topic

        def on_msg(msg):
            self.writer.write(record_topic, msg_to_dict(msg), time.time_ns(), type_name=type_name)
            self.counts[topic] += 1
            self._dirty = True
            if topic in ("optimizer_progress", "run_result", "run_config"):
                self.flush()

        return on_msg

    def _periodic_flush(self):
        if self._dirty:
            self.flush()

    def flush(self):
        self.writer.flush()
        self._dirty = False

    def close(self):
        """Finish the file (summary, footer). Call before destroying the node."""
        self.writer.close()


def main(argv=None) -> int:
    import argparse

    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else ["tilt_recorder", *argv])
    p = argparse.ArgumentParser(prog="tilt_recorder", description=__doc__.split("\n\n")[0],
                                epilog="ROS arguments follow --ros-args, e.g. --ros-args -r __ns:=/suite1 to "
                                       "record a namespaced suite")
    p.add_argument("out", help="MCAP file to write (refused if it exists)")
    p.add_argument("--topics", nargs="+", default=list(SUBSCRIBED),
                   help=f"suite topics to record (default: {' '.join(SUBSCRIBED)})")
    try:
        rest = remove_ros_args(argv)
    except Exception as exc:  # noqa: BLE001 - rcl's parser: one line, not a traceback
        sys.stderr.write(f"tilt_recorder: error: bad ROS arguments: {exc}\n")
        return 2
    args = p.parse_args(rest[1:])
    out = Path(args.out)
    problem = ""
    if out.exists():
        problem = f"{out} exists; not writing over it"
    elif not out.parent.is_dir():
        problem = f"folder {out.parent} does not exist"
    if problem:
        sys.stderr.write(f"tilt_recorder: error: {problem}\n")
        return 2
    localhost_default()
    rclpy.init(args=argv)
    try:
        node = RecorderNode(args.out, topics=args.topics)
    except ValueError as exc:  # an unknown topic: refused before the file exists
        sys.stderr.write(f"tilt_recorder: error: {exc}\n")
        rclpy.shutdown()
        return 2
    from rclpy.executors import ExternalShutdownException

    interrupted = False
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:  # Ctrl-C: finish the file
        interrupted = True
    except ExternalShutdownException:  # SIGTERM: the same
        pass
    except Exception:  # noqa: BLE001
        # a Ctrl-C racing a message being taken (rclpy's take or wait-set set-up on a context
        # being shut down) is a stop, not a failure: the file is finished all the same
        if rclpy.ok():
            raise
    finally:
        with _uninterruptible():
            if interrupted:
                await_signal_shutdown(node.context)
            node.close()
            node.destroy_node()
            if rclpy.ok():
                rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
