"""ROS 2 surrogate node: the trained RBF network, forward and inverse, in the loop.

Services
    ``predict_forward`` (tilt_interfaces/srv/PredictForward): ``Y = f(X)`` and optionally
    the Jacobian ``dY/dX`` (``RBFNetwork.predict`` / ``.jacobian``). Rows outside the
    network's training domain are refused (the error names the rows) unless
    ``check_bounds`` is false: an RBF network far from its centres answers its bias.
    ``solve_inverse`` (tilt_interfaces/srv/SolveInverse): with some inputs held (state),
    the free inputs (controls) that give the wanted outputs (``tilt_surrogate.inverse``).
Topics
    ``network`` (published, tilt_interfaces/msg/NetworkDescription, transient local):
    the loaded network, on every (re)load.
    ``state_command`` (subscribed, tilt_interfaces/msg/StateCommand) ->
    ``control_command`` (published, tilt_interfaces/msg/ControlCommand): one answer per
    command, at the rate the commands come.
Parameters
    ``network_file`` (string, default ""): the network file (``RBFNetwork.save``). Setting
    it (again) reloads; a missing, corrupt, oversized or not-regular file (a FIFO, a
    device such as /dev/zero, a folder) is refused (the parameter change fails with the
    reason) and the previous network stays in service.
    ``max_file_bytes`` (int, default 64 MiB): the largest network file read.
    ``max_batch`` (int, default 100000): largest number of rows per request.
    ``check_bounds`` (bool, default true): refuse inputs (predict_forward rows, held state
    values of the inverse) outside the network's training domain.
    ``request_queue_depth`` (int, default 4096, read at start): requests a service holds
    unanswered. ROS's default service QoS keeps the last 10 and drops older ones silently,
    so a burst of more than 10 outstanding calls lost calls (issue 13, item 23). A client
    that keeps more than 10 calls outstanding needs the same on its side (its responses
    queue): ``create_client(..., qos_profile=QoSProfile(depth=N))``; see docs/ros.md.

    ``load_wait_s`` (float s, default 0.5): how long a ``network_file`` change waits for the
    file. A file read and checked by then (any usual network: a few ms) gives the change its
    answer (refused with the reason, or done). A longer read goes on in a thread of its own:
    the change is accepted, the network in service keeps answering until the new one is
    whole, and if the late read fails, ``load_error`` says why and ``network_file`` is put back.
    A change that is refused (a bad file, or any bad parameter of the same set: every other
    parameter is checked first) does not cancel a late read an earlier change began.
    Within 0..600 s.

Threading: ``main`` spins a SingleThreadedExecutor (the fastest round trip; a
MultiThreadedExecutor added about 0.25 ms to a predict_forward round trip, measured), and
no callback waits for a file more than ``load_wait_s``. The services and the topic sit in a
reentrant callback group, for a caller who spins the node on a MultiThreadedExecutor.

All logic is in tilt_surrogate's cores (rbf.py, inverse.py); this node translates messages.
"""
from __future__ import annotations

import json
import os
import stat
import threading

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from tilt_interfaces.msg import ControlCommand, NetworkDescription, StateCommand
from tilt_interfaces.srv import PredictForward, SolveInverse

from tilt_msgs_py import conversions as cv
from tilt_msgs_py.ros_setup import check_start_up_parameters, refuse_parameters, spin_node
from tilt_surrogate.rbf import NetworkFileError, RBFNetwork

__all__ = ["SurrogateNode", "main", "NETWORK_QOS", "read_network_file", "MAX_FILE_BYTES", "service_qos",
           "REQUEST_QUEUE_DEPTH"]

#: late joiners (recorder, dashboards) get the current network description
NETWORK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: default ``request_queue_depth``: 8 clients with 500 calls outstanding each fit
REQUEST_QUEUE_DEPTH = 4096


def service_qos(depth: int = REQUEST_QUEUE_DEPTH) -> QoSProfile:
    """Reliable, volatile, keep the last ``depth`` requests (or, on a client, responses)."""
    if int(depth) < 1:
        raise ValueError(f"request_queue_depth must be at least 1, got {depth}")
    return QoSProfile(depth=int(depth), history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


#: default ``max_file_bytes``: a 10,000-neuron, 18-input network file is about 4 MB
MAX_FILE_BYTES = 64 * 2**20
#: the longest load_wait_s (s): a finite wait (threading's timeouts overflow near 9e9 s)
MAX_LOAD_WAIT_S = 600.0

_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISDIR, "a folder"), (stat.S_ISSOCK, "a socket"))


def read_network_file(path, max_bytes: int = MAX_FILE_BYTES) -> RBFNetwork:
    """``RBFNetwork`` from ``path``, reading a regular file of at most ``max_bytes`` only.

    The file is opened non-blocking (a FIFO does not wait for a writer) and checked on the
    open descriptor (no race with a swapped path): anything but a regular file, or a file
    over the limit, is a :class:`NetworkFileError` before a byte is read.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise NetworkFileError(f"cannot read network file {path}: {exc.strerror or exc}") from exc
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((k for test, k in _KINDS if test(st.st_mode)), "not a regular file")
            raise NetworkFileError(f"network file {path} is {kind}; only a regular file is read")
        if st.st_size > max_bytes:
            raise NetworkFileError(f"network file {path} is {st.st_size} bytes, over max_file_bytes={max_bytes}")
        chunks, n = [], 0
        while True:
            b = os.read(fd, min(1 << 20, max_bytes + 1 - n))
            if not b:
                break
            chunks.append(b)
            n += len(b)
            if n > max_bytes:
                raise NetworkFileError(f"network file {path} grew past max_file_bytes={max_bytes} while read")
    finally:
        os.close(fd)
    raw = b"".join(chunks)
    if not raw.strip():
        raise NetworkFileError(f"network file {path} is empty")
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise NetworkFileError(f"network file {path} is truncated or not JSON ({exc})") from exc
    return RBFNetwork.from_dict(data, source=f"network file {path}")


def _outside(bounds: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Where values of ``X`` (columns as the rows of ``bounds``, (d, 2)) lie outside them,
    beyond a relative 1e-9 (as the model node's check)."""
    tol = 1e-9 * np.maximum(1.0, np.abs(bounds))
    return (X < bounds[:, 0] - tol[:, 0]) | (X > bounds[:, 1] + tol[:, 1])


def _check_domain(net: RBFNetwork, X: np.ndarray, columns=None, what: str = "input") -> None:
    """Refuse rows of ``X`` (network columns ``columns``, default all) outside the network's
    training domain, naming the first value and the rows (as the model node does)."""
    idx = np.arange(net.n_inputs) if columns is None else np.asarray(columns, dtype=int)
    b = net.bounds[idx]
    out = _outside(b, X)
    if not out.any():
        return
    rows = np.flatnonzero(out.any(axis=1))
    i = int(rows[0])
    j = int(np.flatnonzero(out[i])[0])
    name = net.input_names[idx[j]]
    listed = ", ".join(str(int(r)) for r in rows[:20]) + (", ..." if rows.size > 20 else "")
    raise ValueError(f"{what} {name!r} of point {i} is {X[i, j]:g}, outside the network's training domain "
                     f"[{b[j, 0]:g}, {b[j, 1]:g}]; {rows.size} of {X.shape[0]} point(s) out of domain "
                     f"(rows {listed}); set check_bounds false to extrapolate")


class InverseUnavailable(RuntimeError):
    pass


def _inverse_core():
    try:
        from tilt_surrogate.inverse import solve_inverse
    except ImportError as exc:
        raise InverseUnavailable(f"inverse model not available (tilt_surrogate.inverse: {exc})") from exc
    return solve_inverse


def _parameter_error(name: str, value) -> str:
    """Why a value of one of the node's size/time parameters cannot work ("" when it can)."""
    if name == "load_wait_s" and not 0.0 <= float(value) <= MAX_LOAD_WAIT_S:
        return f"load_wait_s must be within 0..{MAX_LOAD_WAIT_S:g} s, got {value!r}"
    if name in ("max_batch", "max_file_bytes", "request_queue_depth") and int(value) < 1:
        return f"{name} must be at least 1, got {value!r}"
    return ""


def _field(name: str, flat, rows: int, cols: int) -> np.ndarray:
    """A request's flat array as ``(rows, cols)``; a wrong size names the field."""
    try:
        return cv.to_matrix(flat, rows, cols)
    except cv.ConversionError as exc:
        raise ValueError(f"{name}: {exc}") from None


class SurrogateNode(Node):
    def __init__(self, node_name: str = "surrogate_node", **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameter("network_file", "",
                               ParameterDescriptor(description="RBF network file to serve; set again to reload"))
        self.declare_parameter("max_batch", 100_000, ParameterDescriptor(description="largest rows per request"))
        self.declare_parameter("max_file_bytes", MAX_FILE_BYTES,
                               ParameterDescriptor(description="largest network file read (bytes)"))
        self.declare_parameter("check_bounds", True, ParameterDescriptor(
            description="refuse inputs outside the network's training domain"))
        self._lock = threading.Lock()
        self.network: RBFNetwork | None = None
        self.network_file: str = ""
        self.load_error: str = ""
        self.n_loads = 0
        self._load_gen = 0  # network_file changes begun
        self._accepted_gen = 0  # the last one accepted (a refused change does not cancel a pending load)
        self._reverting = False
        self.declare_parameter("load_wait_s", 0.5, ParameterDescriptor(
            description="s a network_file change waits for the file; a longer load goes on in the background"))
        self.network_pub = self.create_publisher(NetworkDescription, "network", NETWORK_QOS)
        self.control_pub = self.create_publisher(ControlCommand, "control_command", 10)
        # answered while a reload runs in the parameter callback (default group), on a
        # MultiThreadedExecutor; reentrant: calls do not wait for each other
        serve = ReentrantCallbackGroup()
        self.declare_parameter("request_queue_depth", REQUEST_QUEUE_DEPTH, ParameterDescriptor(
            read_only=True, description="requests a service holds unanswered (ROS default 10 drops a burst)"))
        # every start-up value checked before anything is served (one line, exit 2)
        check_start_up_parameters(self, ("load_wait_s", "max_batch", "max_file_bytes", "request_queue_depth"),
                                  _parameter_error)
        sqos = service_qos(int(self.get_parameter("request_queue_depth").value))
        self.create_service(PredictForward, "predict_forward", self._on_predict, qos_profile=sqos,
                            callback_group=serve)
        self.create_service(SolveInverse, "solve_inverse", self._on_inverse, qos_profile=sqos, callback_group=serve)
        self.create_subscription(StateCommand, "state_command", self._on_state_command, 10, callback_group=serve)
        path = str(self.get_parameter("network_file").value)
        if path:
            err = self.load(path)
            if err:
                self.get_logger().error(f"starting without a network: {err}")
        else:
            self.get_logger().warning("no network_file given; set the parameter to load one")
        self.add_on_set_parameters_callback(self._on_set_parameters)

    # -- network ----------------------------------------------------------------------------
    def _read(self, path: str, max_bytes: int | None = None):
        """``(network, "")`` or ``(None, error)``; never raises. ``max_bytes``: the limit of
        the parameter set being applied (default: the parameter's current value)."""
        if max_bytes is None:
            max_bytes = int(self.get_parameter("max_file_bytes").value)
        try:
            return read_network_file(path, int(max_bytes)), ""
        except NetworkFileError as exc:
            return None, str(exc)
        except Exception as exc:  # noqa: BLE001 - never lose the old network to a bad file
            return None, f"cannot load network file {path}: {type(exc).__name__}: {exc}"

    def _install(self, net, path: str, error: str, gen: int | None = None) -> str:
        """Serve ``net`` (or keep the old network and record ``error``); returns the error.
        With ``gen`` (a late load), only while no later network_file change was accepted."""
        if net is not None:
            with self._lock:
                if gen is not None and gen != self._accepted_gen:
                    return ""  # a later accepted change won while this one was read
                self.network, self.network_file, self.load_error = net, str(path), ""
                self.n_loads += 1
            self.get_logger().info(f"loaded {net!r} from {path}")
            self.network_pub.publish(cv.network_description(net, source=str(path)))
            return ""
        with self._lock:
            if gen is not None and gen != self._accepted_gen:
                return error  # a later accepted change won: its state stands
            self.load_error = error
        kept = f"; keeping {self.network_file}" if self.network is not None else ""
        self.get_logger().error(self.load_error + kept)
        return self.load_error

    def load(self, path: str) -> str:
        """Load ``path`` now; returns "" on success, else the error (the old network stays)."""
        net, error = self._read(path)
        return self._install(net, path, error)

    def _load_async(self, path: str, max_bytes: int | None = None, wait_s: float | None = None) -> str:
        """Read ``path`` in a thread of its own and wait ``load_wait_s`` for it. Done by then
        (any file of a usual size), its result is the answer to the parameter change, as with
        :meth:`load`. Not done, the change is accepted at once, the old network serves until
        the new one is whole, and a failure then puts ``network_file`` back (:meth:`_finish`).
        ``max_bytes`` and ``wait_s``: ``max_file_bytes`` and ``load_wait_s`` of the same
        parameter set, which apply to this load (default: the current values)."""
        if wait_s is None:
            wait_s = float(self.get_parameter("load_wait_s").value)
        with self._lock:
            self._load_gen += 1
            gen = self._load_gen
        previous = self.network_file
        state = {"done": False, "late": False}
        guard, finished = threading.Lock(), threading.Event()

        def work():
            net, error = self._read(path, max_bytes)
            with guard:
                state.update(done=True, net=net, error=error)
                late = state["late"]
            finished.set()
            if late:
                self._finish(gen, path, net, error, previous)

        threading.Thread(target=work, name="network_file load", daemon=True).start()
        finished.wait(float(wait_s))
        with guard:
            if not state["done"]:
                state["late"] = True
                with self._lock:  # before the worker can see "late"
                    self._accepted_gen = gen
        if state["late"]:
            self.get_logger().warning(f"network file {path} is still being read; "
                                      f"{previous or 'no network'} serves until it is loaded")
            return ""
        if state["net"] is not None:
            with self._lock:
                self._accepted_gen = gen
        return self._install(state["net"], path, state["error"])

    def _finish(self, gen: int, path: str, net, error: str, previous: str) -> None:
        """A load that outlived ``load_wait_s`` (in its thread): serve it, or keep the old
        network and put ``network_file`` back (from the executor, in a one-shot timer)."""
        with self._lock:
            stale = gen != self._accepted_gen
        if stale:
            return  # a later accepted network_file change won
        if self._install(net, path, error, gen=gen) == "":
            return
        with self._lock:  # what serves now (an earlier late load may have finished meanwhile)
            previous = self.network_file  # "" when none: the parameter goes back to no file

        def revert():
            timer.cancel()
            self.destroy_timer(timer)
            if self.get_parameter("network_file").value == path:
                self._reverting = True
                try:
                    self.set_parameters([Parameter("network_file", value=previous)])
                finally:
                    self._reverting = False

        timer = self.create_timer(0.0, revert)

    def _on_set_parameters(self, params):
        # every other parameter is checked before a network is loaded: a set that is refused
        # (also an atomic one) changes nothing
        refused = refuse_parameters(params, _parameter_error)
        if refused is not None:
            return refused
        # limits set together with network_file apply to its load (they are not in effect
        # until this callback accepts the set)
        given = {p.name: p.value for p in params}
        for p in params:
            if p.name == "network_file":
                path = str(p.value or "")
                if self._reverting:
                    continue  # putting back the file in service after a failed late load
                if not path:
                    return SetParametersResult(successful=False, reason="network_file must not be empty")
                err = self._load_async(path, given.get("max_file_bytes"), given.get("load_wait_s"))
                if err:
                    kept = f" (still serving {self.network_file})" if self.network is not None else ""
                    return SetParametersResult(successful=False, reason=err + kept)
        return SetParametersResult(successful=True)

    def _net(self) -> RBFNetwork:
        with self._lock:
            net = self.network
        if net is None:
            raise ValueError("no network loaded" + (f" ({self.load_error})" if self.load_error else
                                                    ": set the network_file parameter"))
        return net

    def _max_batch(self, rows) -> None:
        limit = int(self.get_parameter("max_batch").value)
        if int(rows) > limit:
            raise ValueError(f"batch of {rows} points exceeds max_batch={limit}")

    def _columns(self, net: RBFNetwork, names, X) -> np.ndarray:
        """Request columns in the network's order, finite, inside the domain (check_bounds)."""
        X = cv.columns_by_name(X, names, net.input_names, what="the network")
        if not np.all(np.isfinite(X)):
            i, j = np.argwhere(~np.isfinite(X))[0]
            raise ValueError(f"input {net.input_names[j]!r} of point {i} is {X[i, j]}")
        if self.get_parameter("check_bounds").value:
            _check_domain(net, X)
        return X

    # -- forward ------------------------------------------------------------------------------
    def _on_predict(self, req, resp):
        try:
            net = self._net()
            self._max_batch(req.rows)
            X = self._columns(net, list(req.input_names), cv.to_matrix(req.inputs, req.rows, req.cols))
            Y = net.predict(X)
            J = net.jacobian(X) if req.want_jacobian else None
            return cv.predict_response(resp, Y, net.output_names, net.input_names, J)
        except Exception as exc:  # noqa: BLE001 - answer, keep serving
            self.get_logger().warning(f"predict_forward refused: {exc}")
            return cv.error_response(resp, str(exc))

    # -- inverse ------------------------------------------------------------------------------
    def solve(self, state_names, S, wanted_names, W, free_inputs, lower=None, upper=None, x0=None) -> dict:
        """Call the inverse core, which checks the names and shapes (its error is the answer);
        returns arrays (controls, saturated, residual, converged). The node only fills the
        message's partial bounds (lower/upper: empty = the network's) and checks the held
        state against the training domain (check_bounds)."""
        net = self._net()
        core = _inverse_core()
        names = net.input_names
        state_names, wanted_names, free_inputs = list(state_names), list(wanted_names), list(free_inputs)
        if self.get_parameter("check_bounds").value and all(n in names for n in state_names):
            _check_domain(net, np.asarray(S, dtype=float), [names.index(n) for n in state_names], "state")
        bounds = None
        given = [(c, v, w) for c, v, w in ((0, lower, "lower"), (1, upper, "upper")) if v is not None and len(v)]
        free_guess = free_inputs or [n for n in names if n not in state_names]
        if given and all(n in names for n in free_guess):  # else the core names the unknown input
            bounds = net.bounds[[names.index(n) for n in free_guess]]
            for col, values, what in given:
                if len(values) != len(free_guess):
                    raise ValueError(f"{what} has {len(values)} values for the {len(free_guess)} free inputs "
                                     f"{free_guess}")
                bounds[:, col] = values
            if self.get_parameter("check_bounds").value:  # the free inputs' range, as for the state
                domain = net.bounds[[names.index(n) for n in free_guess]]
                beyond = _outside(domain, bounds.T).any(axis=0)  # rows: lower, upper
                out = [f"{n} [{a:g}, {b:g}] (domain [{c:g}, {d:g}])"
                       for n, (a, b), (c, d), far in zip(free_guess, bounds, domain, beyond) if far]
                if out:
                    raise ValueError(f"lower/upper reach outside the network's training domain: {', '.join(out)}; "
                                     f"set check_bounds false to extrapolate")
        res = core(net, S, W, state_names=state_names, wanted_names=wanted_names,
                   free_inputs=free_inputs or None, bounds=bounds, x0=x0)
        free = list(res.free_inputs)
        n = W.shape[0]
        U = np.asarray(res.controls, dtype=float).reshape(n, len(free))
        sat = np.asarray(res.saturated, dtype=bool).reshape(n, len(free))
        resid = np.asarray(res.residual, dtype=float).reshape(n, len(wanted_names))
        conv = np.asarray(res.converged, dtype=bool).reshape(n)
        return {"free": free, "controls": U, "saturated": sat, "residual": resid, "converged": conv}

    def _on_inverse(self, req, resp):
        try:
            n = int(req.rows)
            self._max_batch(n)
            state_names, wanted_names = list(req.state_names), list(req.wanted_names)
            S = _field("state", req.state, n, len(state_names))
            W = _field("wanted", req.wanted, n, len(wanted_names))
            free = list(req.free_inputs)
            x0 = None
            if len(req.initial_guess):  # one value per row and free input (default: every input not held)
                nf = len(free) if free else len([n for n in self._net().input_names if n not in set(state_names)])
                x0 = _field("initial_guess", req.initial_guess, n, nf)
            r = self.solve(state_names, S, wanted_names, W, free,
                           np.asarray(req.lower, dtype=float), np.asarray(req.upper, dtype=float), x0)
        except Exception as exc:  # noqa: BLE001 - answer, keep serving
            self.get_logger().warning(f"solve_inverse refused: {exc}")
            return cv.error_response(resp, str(exc))
        resp.rows = n
        resp.free_inputs = r["free"]
        resp.controls = cv.float64_array(r["controls"])
        resp.saturated = [bool(v) for v in r["saturated"].ravel()]
        resp.wanted_names = wanted_names
        resp.residual = cv.float64_array(r["residual"])
        resp.converged = [bool(v) for v in r["converged"]]
        # success means every row reached its wanted output; per-row flags say which did not
        resp.success = bool(r["converged"].all())
        bad = int((~r["converged"]).sum())
        resp.error = "" if resp.success else f"{bad} of {n} row(s) did not converge (see converged, saturated)"
        return resp

    def _on_state_command(self, msg):
        out = ControlCommand()
        out.header = msg.header
        out.wanted_names = list(msg.wanted_names)
        try:
            S = np.asarray(msg.state, dtype=float).reshape(1, -1)
            W = np.asarray(msg.wanted, dtype=float).reshape(1, -1)
            if S.shape[1] != len(msg.state_names) or W.shape[1] != len(msg.wanted_names):
                raise ValueError("state/wanted values do not match their names")
            r = self.solve(list(msg.state_names), S, list(msg.wanted_names), W, list(msg.free_inputs))
            out.success = bool(r["converged"][0])
            out.error = "" if out.success else "inverse did not converge"
            out.control_names = r["free"]
            out.controls = cv.float64_array(r["controls"][0])
            out.saturated = [bool(v) for v in r["saturated"][0]]
            out.residual = cv.float64_array(r["residual"][0])
        except Exception as exc:  # noqa: BLE001
            out.success = False
            out.error = str(exc)
        self.control_pub.publish(out)


def main(args=None):
    """``ros2 run tilt_surrogate surrogate_node --ros-args -p network_file:=...`` entry point."""
    spin_node(SurrogateNode, args)

if __name__ == "__main__":
    main()
