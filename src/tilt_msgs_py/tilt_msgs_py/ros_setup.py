"""What every process of the suite does before it starts rclpy, in one place.

DDS must not leave the machine unless the user asks: :func:`localhost_default` sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` where the environment chose no range (a user
who exported ``SUBNET`` or ``SYSTEM_DEFAULT`` keeps it; an empty value counts as unset,
since rcl would read it as SUBNET). :func:`spin_node` is the shared
``main`` of the suite's nodes; :func:`guard_parameters` their one way of refusing parameter
values that cannot work. This module imports rclpy only inside its functions.
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading

__all__ = ["localhost_default", "spin_node", "await_signal_shutdown", "make_executor", "executor_kind", "EXECUTORS", "LOOP_EXECUTOR",
           "NodeConfigError", "guard_parameters", "check_start_up_parameters", "refuse_parameters"]


def localhost_default() -> str:
    """Keep DDS discovery on this machine unless the caller chose a range; returns it.

    An empty (or blank) ``ROS_AUTOMATIC_DISCOVERY_RANGE=`` is treated as unset: rcl reads an
    empty value as SUBNET, which nobody asks for by leaving it empty.
    """
    value = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip()
    if not value:
        value = os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return value


@contextlib.contextmanager
def _uninterruptible():
    """Ignore SIGINT (a second Ctrl-C, or one sent to the launch's process group) while the
    node is cleaned up, so it is not cut short by a KeyboardInterrupt traceback; restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def await_signal_shutdown(context, timeout_s: float = 1.0) -> bool:
    """After a Ctrl-C, wait (at most ``timeout_s``) until rclpy's own SIGINT handler has shut
    ``context`` down; True when it is down.

    rclpy's handler shuts the contexts down from a thread of its own, a moment after Python
    raises the KeyboardInterrupt (measured: the context was still valid when the exception
    was caught in 2 of 3 tries, and down 0.6 ms later). Destroying the executor and the node
    while that shutdown runs races it. (CI once saw a node die with SIGSEGV between its first
    Ctrl-C and its clean-up; 520 tries here did not crash, so that this race was the cause
    is inferred, not shown.)
    Where rclpy's handler is not installed (``SignalHandlerOptions.NO``) nobody else will
    shut the context down and this returns at once.
    """
    import time

    from rclpy.signals import SignalHandlerOptions, get_current_signal_handlers_options

    if get_current_signal_handlers_options() not in (SignalHandlerOptions.ALL, SignalHandlerOptions.SIGINT):
        return not context.ok()
    deadline = time.monotonic() + timeout_s
    while context.ok() and time.monotonic() < deadline:
        time.sleep(0.001)
    return not context.ok()


#: the executors a node of the suite can spin on (``TILT_ROS_EXECUTOR``)
EXECUTORS = ("single", "events")
#: the loop launchers' default (bench/bench_loop.py measured fewer deadline misses and a
#: shorter call tail with rclpy.experimental.EventsExecutor than with SingleThreadedExecutor)
LOOP_EXECUTOR = "events"


def executor_kind(kind: str | None = None) -> str:
    """``kind`` (default: the environment's ``TILT_ROS_EXECUTOR``, else "single"), checked
    against :data:`EXECUTORS` and normalized."""
    kind = (kind or os.environ.get("TILT_ROS_EXECUTOR", "") or "single").strip().lower()
    if kind not in EXECUTORS:
        raise ValueError(f"unknown executor {kind!r} (TILT_ROS_EXECUTOR); use one of {', '.join(EXECUTORS)}")
    return kind


def make_executor(kind: str | None = None, *, threads: int = 0, context=None):
    """The executor a node process spins: ``threads`` > 0 a MultiThreadedExecutor, else
    ``kind`` (default: the environment's ``TILT_ROS_EXECUTOR``, else "single"): "single"
    rclpy's SingleThreadedExecutor, "events" rclpy.experimental.EventsExecutor (C++)."""
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

    if threads > 0:
        return MultiThreadedExecutor(num_threads=threads, context=context)
    if executor_kind(kind) == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin(executor, context) -> None:
    """``executor.spin()``; an EventsExecutor by ``spin_once`` until the context shuts
    down (its own ``spin`` does not return on shutdown in rclpy 7.1)."""
    if type(executor).__name__ != "EventsExecutor":
        executor.spin()
        return
    while context.ok():
        executor.spin_once(timeout_sec=0.1)


class NodeConfigError(ValueError):
    """A node's start-up parameters cannot work (an unknown plant name, a bad size):
    :func:`spin_node` prints it as one line and exits with status 2."""


def refuse_parameters(params, parameter_error):
    """The ``SetParametersResult`` refusing the first of ``params`` that
    ``parameter_error(name, value)`` objects to (its reason), or None when none is."""
    for p in params:
        why = parameter_error(p.name, p.value)
        if why:
            from rcl_interfaces.msg import SetParametersResult

            return SetParametersResult(successful=False, reason=why)
    return None


def check_start_up_parameters(node, names, parameter_error) -> None:
    """Raise :class:`NodeConfigError` when a start-up value of ``names`` cannot work."""
    for name in names:
        why = parameter_error(name, node.get_parameter(name).value)
        if why:
            raise NodeConfigError(why)


def guard_parameters(node, names, parameter_error) -> None:
    """Check the start-up values of ``names`` and refuse every later set that
    ``parameter_error(name, value)`` objects to, with its reason."""
    from rcl_interfaces.msg import SetParametersResult

    check_start_up_parameters(node, names, parameter_error)
    node.add_on_set_parameters_callback(
        lambda params: refuse_parameters(params, parameter_error) or SetParametersResult(successful=True))


def spin_node(make_node, args=None, *, threads: int = 0) -> None:
    """``rclpy.init``, build the node, spin until Ctrl-C or shutdown, clean up.

    ``threads`` > 0 spins a MultiThreadedExecutor with that many threads (for nodes whose
    callbacks wait on other services), else a SingleThreadedExecutor.
    """
    localhost_default()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    try:
        node = make_node()
    except NodeConfigError as exc:
        import sys

        sys.stderr.write(f"error: {exc}\n")
        rclpy.shutdown()
        raise SystemExit(2) from None
    executor = make_executor(threads=threads)
    executor.add_node(node)
    interrupted = False
    try:
        spin(executor, node.context)
    except KeyboardInterrupt:
        interrupted = True
    except ExternalShutdownException:
        pass
    except Exception:  # noqa: BLE001
        # a shutdown (Ctrl-C, SIGTERM) racing the executor's wait-set set-up surfaces as
        # an RCLError "context is not valid": that is a stop, not a failure
        if rclpy.ok():
            raise
    finally:
        with _uninterruptible():
            if interrupted:  # let rclpy's signal thread finish its shutdown first
                await_signal_shutdown(node.context)
            executor.shutdown()
            node.destroy_node()
            if rclpy.ok():
                rclpy.shutdown()
