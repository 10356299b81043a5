"""A ROS model client: a :class:`~tilt_model.plant.Plant` whose evaluations are service calls.

:class:`RosModelPlant` answers ``evaluate`` / ``evaluate_batch`` by calling the model
node's ``evaluate_model`` service (tilt_interfaces/srv/EvaluateModel), one call per batch,
so the optimizer (``tilt_optimizer.run.runner.run_case(..., model=...)``) never knows whether its
true values come from an in-process plant or from ROS.

* Never hangs: every call waits at most ``timeout`` seconds; an unanswered call is retried
  (``retries`` more times, on the next model node when there are several); after that a
  :class:`ModelServiceError` says which service did not answer.  With several model
  nodes, a part whose node's service is not ready goes to a ready one at once.
* A refused request (``success=false``: bad input, unknown plant) is not retried: it
  raises :class:`~tilt_model.plant.PlantError` with the service's error text.
* One batch can be spread over several model nodes (``namespaces``): the rows are split,
  the parts sent concurrently and the answers put back in order.

Threading: the client has its own node and a single-threaded executor spinning in a
daemon thread, so ``evaluate`` may be called from any thread -- including a service
callback of another node that is blocked until the answer comes (the optimizer node's
``run_case``) -- without deadlock.
"""
from __future__ import annotations

import itertools
import re
import threading
import time
from typing import Sequence

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from tilt_interfaces.srv import EvaluateModel

from tilt_model.plant import Plant, PlantError
from tilt_msgs_py import conversions as cv

__all__ = ["RosModelPlant", "ModelServiceError", "template_plant"]

_ids = itertools.count()


class _TooBig(Exception):
    def __init__(self, message: str, limit: int):
        super().__init__(message)
        self.limit = limit


class ModelServiceError(RuntimeError):
    """The model service did not answer (not reachable, timed out after all retries)."""


def template_plant(name: str) -> Plant:
    """The in-process plant called ``name`` (a plant, or a case name as the model node
    takes it: ``peaks20`` is ``peaks``): the client's source of names, units, bounds."""
    from tilt_model.model_node import resolve_plant

    return resolve_plant(name)


def _ns_service(ns: str, service: str) -> str:
    if service.startswith("/"):
        return service
    ns = (ns or "").strip()
    if not ns:
        return service
    return ns.rstrip("/") + "/" + service if ns.startswith("/") else "/" + ns.strip("/") + "/" + service


class RosModelPlant(Plant):
    """A plant evaluated by the ``evaluate_model`` service of one or more model nodes.

    Parameters
    ----------
    plant : str
        Plant or case name sent in each request (the model node resolves it).
    template : Plant, optional
        Where the names, units and bounds come from (default: :func:`template_plant`).
    context : rclpy Context, optional
        The context for the client's own node (default: the global one; rclpy must be
        initialized).
    namespaces : sequence of str
        Namespaces of the model nodes (``["/m1", "/m2"]``); ``[""]`` = the default one.
    service : str
        Service name relative to each namespace.
    timeout : float
        Seconds one attempt may take (waiting for the service plus the answer).
    retries : int
        Further attempts after the first one fails to get an answer.
    max_rows_per_call : int
        Larger batches are split into several calls; lowered automatically when a model
        node answers that a batch exceeds its ``max_batch``.
    """

    def __init__(self, plant: str, *, template: Plant | None = None, context=None,
                 namespaces: Sequence[str] = ("",), service: str = "evaluate_model",
                 timeout: float = 10.0, retries: int = 3, retry_delay: float = 0.1,
                 max_rows_per_call: int = 50_000, node_name: str | None = None):
        tmpl = template if template is not None else template_plant(plant)
        self.plant_name = str(plant)
        self.name = tmpl.name
        self.description = f"{tmpl.description} (via ROS service {service})"
        self.inputs = tuple(tmpl.inputs)
        self.outputs = tuple(tmpl.outputs)
        self.timeout = float(timeout)
        self.retries = int(retries)
        self.retry_delay = float(retry_delay)
        self.max_rows_per_call = int(max_rows_per_call)
        self.n_calls = 0  # service calls answered
        self.n_retries = 0
        self._closed = False
        self.spin_error: Exception | None = None
        if not namespaces:
            namespaces = ("",)
        self.node = Node(node_name or f"tilt_model_client_{next(_ids)}", context=context)
        group = ReentrantCallbackGroup()
        self.service_names = [_ns_service(ns, service) for ns in namespaces]
        self.clients = [self.node.create_client(EvaluateModel, s, callback_group=group) for s in self.service_names]
        self._executor = SingleThreadedExecutor(context=self.node.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f"{self.node.get_name()}_spin", daemon=True)
        self._thread.start()

    # -- lifecycle ----------------------------------------------------------------------
    def _spin(self):
        try:
            while not self._closed and self.node.context.ok():
                self._executor.spin_once(timeout_sec=0.05)
        except Exception as exc:  # noqa: BLE001 - kept, so a later call says why nothing answers
            if not self._closed and self.node.context.ok():
                self.spin_error = exc
                try:
                    self.node.get_logger().error(f"model client spin thread stopped: {type(exc).__name__}: {exc}")
                except Exception:  # noqa: BLE001
                    pass

    def close(self) -> None:
        """Stop the spin thread and destroy the client node (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._thread.join(timeout=2.0)
        try:
            self._executor.shutdown(timeout_sec=1.0)
        except Exception:  # noqa: BLE001
            pass
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def wait_for_service(self, timeout: float | None = None) -> bool:
        """True once every model node's service is available (within ``timeout``)."""
        end = time.monotonic() + (self.timeout if timeout is None else timeout)
        for c in self.clients:
            if not c.wait_for_service(timeout_sec=max(0.0, end - time.monotonic())):
                return False
        return True

    # -- evaluation ---------------------------------------------------------------------
    def _send(self, ci: int, X: np.ndarray):
        req = cv.evaluate_request(self.plant_name, self.input_names, X, self.output_names)
        fut = self.clients[ci].call_async(req)
        done = threading.Event()
        fut.add_done_callback(lambda _f: done.set())
        return fut, done

    def _await(self, ci: int, fut, done: threading.Event, deadline: float):
        # wait in short slices so that a shutdown (SIGINT/SIGTERM of the node) ends the
        # wait at once instead of after the whole timeout and its retries
        while not done.wait(timeout=max(0.0, min(0.1, deadline - time.monotonic()))):
            if not self.node.context.ok():
                raise ModelServiceError("the ROS context was shut down while waiting for the model service")
            if time.monotonic() >= deadline:
                break
        if not done.is_set():
            try:
                self.clients[ci].remove_pending_request(fut)
            except Exception:  # noqa: BLE001
                pass
            fut.cancel()
            return None
        return fut.result()

    def _pick_client(self, attempt: int, preferred: int) -> int:
        """The preferred client on the first try if its service is ready, else (and on
        every retry) the next ready one: a model node that has gone costs no timeout once
        the graph shows it gone (failover)."""
        n = len(self.clients)
        if n == 1 or (attempt == 0 and self.clients[preferred].service_is_ready()):
            return preferred
        for k in range(1, n + 1):
            ci = (preferred + attempt + k - 1) % n
            if self.clients[ci].service_is_ready():
                return ci
        return (preferred + attempt) % n

    def _evaluate(self, x: np.ndarray):
        if self._closed:
            raise ModelServiceError("this RosModelPlant is closed")
        if self.spin_error is not None:
            raise ModelServiceError(f"the model client's spin thread stopped: {self.spin_error!r}")
        for _ in range(3):
            try:
                return self._evaluate_parts(x)
            except _TooBig as exc:  # the model node's max_batch is smaller: split finer, again
                if exc.limit >= self.max_rows_per_call:
                    raise PlantError(str(exc)) from None
                self.max_rows_per_call = exc.limit
        return self._evaluate_parts(x)

    def _evaluate_parts(self, x: np.ndarray):
        n = x.shape[0]
        if n == 0:
            return np.zeros((0, self.output_dim)), np.zeros(0, dtype=bool)
        n_parts = max(len(self.clients), -(-n // self.max_rows_per_call))
        n_parts = min(n_parts, n)
        bounds = np.linspace(0, n, n_parts + 1).astype(int)
        parts = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        Y = np.full((n, self.output_dim), np.nan)
        ok = np.zeros(n, dtype=bool)
        pending = {i: 0 for i in range(len(parts))}  # part -> attempt number
        errors: dict[int, str] = {}
        while pending:
            # send every pending part at once (concurrently over the model nodes)
            inflight = []
            deadline = time.monotonic() + self.timeout
            for pi, attempt in pending.items():
                ci = self._pick_client(attempt, pi % len(self.clients))
                client = self.clients[ci]
                if not client.service_is_ready() and not client.wait_for_service(
                        timeout_sec=max(0.0, deadline - time.monotonic())):
                    inflight.append((pi, ci, None, None))
                    continue
                a, b = parts[pi]
                fut, done = self._send(ci, x[a:b])
                inflight.append((pi, ci, fut, done))
            for pi, ci, fut, done in inflight:
                resp = None if fut is None else self._await(ci, fut, done, deadline)
                if resp is None:
                    attempt = pending[pi] + 1
                    what = "not available" if fut is None else f"no answer within {self.timeout:g} s"
                    errors[pi] = f"{self.service_names[ci]}: {what}"
                    if attempt > self.retries:
                        raise ModelServiceError(
                            f"model service for plant {self.plant_name!r} failed after {attempt} attempt(s) "
                            f"of {self.timeout:g} s each: {errors[pi]}"
                        )
                    pending[pi] = attempt
                    self.n_retries += 1
                    continue
                if not resp.success:
                    m = re.search(r"exceeds max_batch=(\d+)", resp.error)
                    if m:
                        raise _TooBig(resp.error, max(1, int(m.group(1))))
                    raise PlantError(f"model service {self.service_names[ci]} refused the request: {resp.error}")
                a, b = parts[pi]
                Yp, okp, _msgs, names = cv.response_to_arrays(resp)
                if names != self.output_names or Yp.shape != (b - a, self.output_dim):
                    raise ModelServiceError(
                        f"{self.service_names[ci]} answered outputs {names} of shape {Yp.shape}, "
                        f"expected {self.output_names} of shape {(b - a, self.output_dim)}"
                    )
                Y[a:b], ok[a:b] = Yp, okp
                self.n_calls += 1
                del pending[pi]
            if pending:
                time.sleep(self.retry_delay)
        return Y, ok

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass


