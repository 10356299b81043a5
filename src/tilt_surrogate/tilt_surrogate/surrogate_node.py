"""ROS 2 surrogate node: the trained RBF network, forward and inverse, in the loop.

Services
    ``predict_forward`` (tilt_interfaces/srv/PredictForward): ``Y = f(X)`` and optionally
    the Jacobian ``dY/dX`` (``RBFNetwork.predict`` / ``.jacobian``).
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
    it (again) reloads; a missing or corrupt file is refused (the parameter change fails
    with the reason) and the previous network stays in service.
    ``max_batch`` (int, default 100000): largest number of rows per request.

All logic is in tilt_surrogate's cores (rbf.py, inverse.py); this node translates messages.
"""
from __future__ import annotations

import threading

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from tilt_interfaces.msg import ControlCommand, NetworkDescription, StateCommand
from tilt_interfaces.srv import PredictForward, SolveInverse

from tilt_msgs_py import conversions as cv
from tilt_msgs_py.ros_setup import spin_node
from tilt_surrogate.rbf import NetworkFileError, RBFNetwork

__all__ = ["SurrogateNode", "main", "NETWORK_QOS"]

#: late joiners (recorder, dashboards) get the current network description
NETWORK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


class InverseUnavailable(RuntimeError):
    pass


def _inverse_core():
    try:
        from tilt_surrogate.inverse import solve_inverse
    except ImportError as exc:
        raise InverseUnavailable(f"inverse model not available (tilt_surrogate.inverse: {exc})") from exc
    return solve_inverse


class SurrogateNode(Node):
    def __init__(self, node_name: str = "surrogate_node", **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameter("network_file", "",
                               ParameterDescriptor(description="RBF network file to serve; set again to reload"))
        self.declare_parameter("max_batch", 100_000, ParameterDescriptor(description="largest rows per request"))
        self._lock = threading.Lock()
        self.network: RBFNetwork | None = None
        self.network_file: str = ""
        self.load_error: str = ""
        self.n_loads = 0
        self.network_pub = self.create_publisher(NetworkDescription, "network", NETWORK_QOS)
        self.control_pub = self.create_publisher(ControlCommand, "control_command", 10)
        self.create_service(PredictForward, "predict_forward", self._on_predict)
        self.create_service(SolveInverse, "solve_inverse", self._on_inverse)
        self.create_subscription(StateCommand, "state_command", self._on_state_command, 10)
        path = str(self.get_parameter("network_file").value)
        if path:
            err = self.load(path)
            if err:
                self.get_logger().error(f"starting without a network: {err}")
        else:
            self.get_logger().warning("no network_file given; set the parameter to load one")
        self.add_on_set_parameters_callback(self._on_set_parameters)

    # -- network ----------------------------------------------------------------------------
    def load(self, path: str) -> str:
        """Load ``path``; returns "" on success, else the error (the old network stays)."""
        try:
            net = RBFNetwork.load(path)
        except NetworkFileError as exc:
            self.load_error = str(exc)
        except Exception as exc:  # noqa: BLE001 - never lose the old network to a bad file
            self.load_error = f"cannot load network file {path}: {type(exc).__name__}: {exc}"
        else:
            with self._lock:
                self.network, self.network_file, self.load_error = net, str(path), ""
                self.n_loads += 1
            self.get_logger().info(f"loaded {net!r} from {path}")
            self.network_pub.publish(cv.network_description(net, source=str(path)))
            return ""
        kept = f"; keeping {self.network_file}" if self.network is not None else ""
        self.get_logger().error(self.load_error + kept)
        return self.load_error

    def _on_set_parameters(self, params):
        for p in params:
            if p.name == "network_file":
                path = str(p.value or "")
                if not path:
                    return SetParametersResult(successful=False, reason="network_file must not be empty")
                err = self.load(path)
                if err:
                    kept = f" (still serving {self.network_file})" if self.network is not None else ""
                    return SetParametersResult(successful=False, reason=err + kept)
            elif p.name == "max_batch" and int(p.value) < 1:
                return SetParametersResult(successful=False, reason="max_batch must be at least 1")
        return SetParametersResult(successful=True)

    def _net(self) -> RBFNetwork:
        with self._lock:
            net = self.network
        if net is None:
            raise ValueError("no network loaded" + (f" ({self.load_error})" if self.load_error else
                                                    ": set the network_file parameter"))
        return net

    def _columns(self, net: RBFNetwork, names, X) -> np.ndarray:
        """Reorder request columns by name into the network's order; check the shape."""
        if X.shape[1] != net.n_inputs:
            raise ValueError(f"network takes {net.n_inputs} input columns ({', '.join(net.input_names)}), "
                             f"the request has cols={X.shape[1]}")
        if names:
            if sorted(names) != sorted(net.input_names) or len(set(names)) != len(names):
                raise ValueError(f"input names {names} do not match the network inputs {net.input_names}")
            X = X[:, [names.index(n) for n in net.input_names]]
        if not np.all(np.isfinite(X)):
            i, j = np.argwhere(~np.isfinite(X))[0]
            raise ValueError(f"input {net.input_names[j]!r} of point {i} is {X[i, j]}")
        return X

    # -- forward ------------------------------------------------------------------------------
    def _on_predict(self, req, resp):
        try:
            net = self._net()
            if int(req.rows) > int(self.get_parameter("max_batch").value):
                raise ValueError(f"batch of {req.rows} points exceeds max_batch={self.get_parameter('max_batch').value}")
            X = self._columns(net, list(req.input_names), cv.to_matrix(req.inputs, req.rows, req.cols))
            Y = net.predict(X)
            J = net.jacobian(X) if req.want_jacobian else None
            return cv.predict_response(resp, Y, net.output_names, net.input_names, J)
        except Exception as exc:  # noqa: BLE001 - answer, keep serving
            self.get_logger().warning(f"predict_forward refused: {exc}")
            return cv.error_response(resp, str(exc))

    # -- inverse ------------------------------------------------------------------------------
    def solve(self, state_names, S, wanted_names, W, free_inputs, lower=None, upper=None, x0=None) -> dict:
        """Call the inverse core; returns arrays (controls, saturated, residual, converged)."""
        net = self._net()
        core = _inverse_core()
        names = net.input_names
        for n in state_names:
            if n not in names:
                raise ValueError(f"state {n!r} is not a network input; inputs are {names}")
        for n in wanted_names:
            if n not in net.output_names:
                raise ValueError(f"wanted {n!r} is not a network output; outputs are {net.output_names}")
        free = list(free_inputs) or [n for n in names if n not in state_names]
        for n in free:
            if n not in names or n in state_names:
                raise ValueError(f"free input {n!r} is not a network input outside the state")
        missing = [n for n in names if n not in free and n not in state_names]
        if missing:
            raise ValueError(f"inputs {missing} are neither state nor free")
        if not wanted_names:
            raise ValueError("no wanted outputs given")
        b = net.bounds[[names.index(n) for n in free]]
        if lower is not None and len(lower):
            b[:, 0] = lower
        if upper is not None and len(upper):
            b[:, 1] = upper
        res = core(net, S, W, state_names=list(state_names), wanted_names=list(wanted_names),
                   free_inputs=free, bounds=b, x0=x0)
        n = W.shape[0]
        U = np.asarray(res.controls, dtype=float).reshape(n, len(free))
        sat = np.asarray(res.saturated, dtype=bool).reshape(n, len(free))
        resid = np.asarray(res.residual, dtype=float).reshape(n, len(wanted_names))
        conv = np.asarray(res.converged, dtype=bool).reshape(n)
        return {"free": free, "controls": U, "saturated": sat, "residual": resid, "converged": conv}

    def _on_inverse(self, req, resp):
        try:
            n = int(req.rows)
            state_names, wanted_names = list(req.state_names), list(req.wanted_names)
            S = cv.to_matrix(req.state, n, len(state_names))
            W = cv.to_matrix(req.wanted, n, len(wanted_names))
            free = list(req.free_inputs)
            x0 = None
            if len(req.initial_guess):
                nf = len(free) if free else None
                x0 = cv.to_matrix(req.initial_guess, n, nf or (len(req.initial_guess) // max(n, 1)))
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
