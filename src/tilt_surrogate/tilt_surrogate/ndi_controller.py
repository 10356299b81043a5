"""ndi_controller: the multi-axis NDI controller (tilt_surrogate.ndi) as a ROS 2 node.

Topics (std_msgs/Float64MultiArray, QoS keep-last 1, reliable: tilt_model.sim_node.LOOP_QOS)
    ``sim/state`` (subscribed) -> ``sim/command`` (published): one command per state, the
    layouts of tilt_model.sim_node. ``sim/done`` (subscribed, transient local): the end; the
    controller then writes its report.
Parameters
    ``scenario`` ("conversion"): scenario name (tilt_surrogate/scenarios) or YAML file:
    the guidance (airspeed / nacelle schedule, height, doublets).
    ``rate_hz`` (0.0): the control rate; 0 = the scenario's. Must equal the sim node's.
    ``inverse`` ("network"): ``network`` or ``random`` (a network file: ``network_file``) or
    ``true`` (the true model, in this process).
    ``surrogate`` ("inprocess"): ``inprocess`` calls tilt_surrogate.inverse in this process
    (the tightest loop); ``service`` calls the surrogate node's ``solve_inverse`` (and once
    ``predict_forward``) under ``surrogate_namespace``, asynchronously (the state callback
    sends the request, the answer's callback publishes the command: one thread, no wait).
    ``embed_surrogate`` (false, ``main`` only): also run a surrogate_node in this process,
    on the same executor (controller + surrogate in one process, service calls in-process).
    ``network_file`` (""), ``surrogate_namespace`` ("/surrogate"), ``report_file`` ("").
    ``command_delay_steps`` (0): must equal the sim node's (see tilt_surrogate.ndi.NDIController).
    ``call_timeout_s`` (2.0): a surrogate request not answered within this is sent again
    (DDS can drop a reply sent before the server matched this client; both services are
    pure functions of the request, so the answer, and a lockstep flight, are the same).

The report (JSON, at ``sim/done`` or shutdown): steps, RMS tracking error per axis, the
surrogate call latencies (median / p99, ms), inverse failures.
"""
from __future__ import annotations

import json
import time
from collections import deque

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String

from . import ndi

__all__ = ["NDIControllerNode", "main", "resolve_scenario"]


def resolve_scenario(name: str):
    from .scenario import load_scenario, scenario_path

    return load_scenario(scenario_path(name))


class NDIControllerNode(Node):
    def __init__(self, node_name: str = "ndi_controller", **kwargs):
        super().__init__(node_name, **kwargs)
        for name, default in (("scenario", "conversion"), ("rate_hz", 0.0), ("inverse", "network"),
                              ("surrogate", "inprocess"), ("network_file", ""), ("surrogate_namespace", "/surrogate"),
                              ("report_file", ""), ("reliability", "reliable"), ("embed_surrogate", False),
                              ("command_delay_steps", 0), ("call_timeout_s", 2.0)):
            self.declare_parameter(name, default)
        gp = lambda n: self.get_parameter(n).value  # noqa: E731
        from tilt_model.sim_node import DONE_QOS, loop_qos

        sc = resolve_scenario(str(gp("scenario")))
        if float(gp("rate_hz")) > 0:
            sc = sc.with_rate(float(gp("rate_hz")))
        self.scenario = sc
        self.kind = str(gp("inverse"))
        self.mode = str(gp("surrogate"))
        if self.kind not in ("network", "random", "true"):
            raise ValueError(f"inverse must be network, random or true, got {self.kind!r}")
        if self.mode not in ("inprocess", "service"):
            raise ValueError(f"surrogate must be inprocess or service, got {self.mode!r}")
        self.guidance = ndi.Guidance(sc)
        self.report_file = str(gp("report_file"))
        if self.kind == "true":
            if self.mode == "service":
                raise ValueError("the true-model inverse runs in this process (surrogate:=inprocess)")
            inv = ndi.TrueInverse()
        else:
            from .rbf import RBFNetwork

            path = str(gp("network_file"))
            if not path:
                raise ValueError("network_file is needed for a network inverse")
            net = RBFNetwork.load(path)
            label = "network" if self.kind == "network" else "random_network"
            if self.mode == "inprocess":
                inv = ndi.NetworkInverse(net, label)
            else:
                inv = ndi.NetworkInverse(None, label, solver=self._no_sync, predictor=self._no_sync, bounds=net.bounds)
                self._setup_clients(str(gp("surrogate_namespace")))
        self.inverse = inv
        self.delay = int(gp("command_delay_steps"))
        self.ctl = ndi.NDIController(inv, self.guidance, dt_s=sc.dt_s, delay_steps=self.delay)
        qos = loop_qos(str(gp("reliability")))
        self._qos = qos
        self.cmd_pub = self.create_publisher(Float64MultiArray, "sim/command", qos)
        self.create_subscription(String, "sim/done", self._on_done, DONE_QOS)
        # the state subscription (which the sim waits for) only once the surrogate answers
        self._wait_timer = None
        if self.mode == "service":
            self._wait_timer = self.create_timer(0.05, self._subscribe_when_ready)
        else:
            self.create_subscription(Float64MultiArray, "sim/state", self._on_state, qos)
        self.rate_err = []
        self.call_ns = []
        self.not_converged = 0
        self.failed_calls = 0
        self.states_seen = 0
        self.busy = False
        self.skipped = 0
        self.held_commands = 0
        self._pending = None
        self._outstanding = None  # (client, request, on_done, future, sent at) of the open request
        self.resent_calls = 0
        self.call_timeout_s = float(gp("call_timeout_s"))
        if not self.call_timeout_s > 0:
            raise ValueError(f"call_timeout_s must be positive, got {self.call_timeout_s}")
        if self.mode == "service":
            self.create_timer(0.1, self._resend_late)
        self._answers = deque(maxlen=16)  # (surfaces, pilot, network output there) of recent answers
        self._published = deque(maxlen=self.delay + 1)  # surfaces sent, the one applied now first
        self.reported = False
        self.first_state = None

    # ------------------------------------------------------------------ service path
    @staticmethod
    def _no_sync(*_a):
        raise RuntimeError("service mode solves asynchronously")

    def _subscribe_when_ready(self):
        if self.solve_client.service_is_ready() and self.predict_client.service_is_ready():
            self._wait_timer.cancel()
            self.create_subscription(Float64MultiArray, "sim/state", self._on_state, self._qos)

    def _call(self, client, req, on_done):
        """Send ``req``; ``on_done(future)`` gets its answer (once; a late answer to a request
        sent again is dropped)."""
        fut = client.call_async(req)
        self._outstanding = (client, req, on_done, fut, time.monotonic())

        def answered(f):
            if self._outstanding is None or self._outstanding[3] is not f:
                return  # an answer to a request that was sent again meanwhile
            self._outstanding = None
            on_done(f)

        fut.add_done_callback(answered)

    def _resend_late(self):
        o = self._outstanding
        if o is None or time.monotonic() - o[4] < self.call_timeout_s:
            return
        client, req, on_done, fut, _ = o
        client.remove_pending_request(fut)
        self.resent_calls += 1
        self.get_logger().warning(f"{client.srv_name}: no answer within {self.call_timeout_s:g} s; sent again")
        self._call(client, req, on_done)

    def _setup_clients(self, ns: str):
        from tilt_interfaces.srv import PredictForward, SolveInverse

        ns = ns.rstrip("/")
        self.solve_client = self.create_client(SolveInverse, f"{ns}/solve_inverse")
        self.predict_client = self.create_client(PredictForward, f"{ns}/predict_forward")
        self._SolveReq, self._PredReq = SolveInverse.Request, PredictForward.Request

    def _solve_request(self, sched, wanted, x0):
        r = self._SolveReq()
        r.rows = 1
        r.state_names = list(ndi.NETWORK_INPUTS[:2])
        r.state = [float(v) for v in sched]
        r.wanted_names = list(ndi.NETWORK_OUTPUTS)
        r.wanted = [float(v) for v in wanted]
        r.free_inputs = list(ndi.PILOT_NAMES)
        r.initial_guess = [float(v) for v in x0]
        return r

    # ------------------------------------------------------------------ loop
    def _publish(self, k: int, out: ndi.ControlOutput, x):
        msg = Float64MultiArray()
        msg.data = [float(k)] + out.surfaces.tolist() + [float(out.nacelle_cmd_deg)]
        self.cmd_pub.publish(msg)
        self._published.append(out.surfaces.copy())
        self._answers.append((out.surfaces.copy(), out.pilot.copy(), getattr(self.inverse, "base", None)))
        self.rate_err.append(np.asarray(x[:3]) - out.rate_cmd)
        self.not_converged += int(not out.inverse_converged)

    def _on_state(self, msg):
        d = np.asarray(msg.data, dtype=float)
        if d.size < 15 or not np.all(np.isfinite(d[:15])):
            self.get_logger().warning("sim/state: malformed message ignored")
            return
        k, t, x = int(d[0]), float(d[1]), d[2:15]
        self.states_seen += 1
        if k == 0:
            self.ctl.reset(x)
            self._published.clear()
            self._answers.clear()
        elif d.size >= 23 and len(self._published) == self._published.maxlen:
            # the sim held an older command (a missed deadline): the increment starts from
            # what was applied, so the measured acceleration matches its inputs
            applied = d[15:23]
            if np.max(np.abs(applied - self._published[0])) > 1e-6:
                # an earlier answer of ours (found by its surfaces) brings its network output
                known = [(pl, b) for sf, pl, b in reversed(self._answers) if np.max(np.abs(sf - applied)) <= 1e-9]
                if known:
                    self.ctl.set_applied(*known[0])
                else:
                    self.ctl.set_applied([applied[5] / ndi.THROW_AIL, applied[3] / ndi.THROW_LON,
                                          applied[7] / ndi.THROW_RUD])
                self.held_commands += 1
        if self.mode == "inprocess":
            t0 = time.perf_counter_ns()
            out = self.ctl.step(t, x)
            self.call_ns.append(time.perf_counter_ns() - t0)
            self._publish(k, out, x)
            return
        if self.busy:  # the last request has no answer yet: keep the newest state for then
            if self._pending is not None:
                self.skipped += 1  # an older waiting state is dropped (a miss at the sim)
            self._pending = msg
            return
        self.busy = True
        ctx = self.ctl.begin(t, x)
        if self.inverse.base is None:
            req = self._PredReq()
            row = np.concatenate([self.inverse.schedule(x), ctx["pilot_ref"]])
            req.input_names, req.rows, req.cols = list(ndi.NETWORK_INPUTS), 1, 5
            req.inputs = [float(v) for v in row]
            req.want_jacobian = False
            self._call(self.predict_client, req, lambda f: self._on_base(f, k, ctx))
            return
        self._send_solve(k, ctx)

    def _on_base(self, fut, k, ctx):
        resp = fut.result()
        if resp is None or not resp.success:
            self.failed_calls += 1
            self.busy = False
            self._pending = None
            return
        self.inverse.base = np.asarray(resp.outputs, dtype=float)
        self._send_solve(k, ctx)

    def _send_solve(self, k, ctx):
        sched, wanted, x0 = self.inverse.request(ctx["x"], ctx["pilot_ref"], ctx["delta"])
        t0 = time.perf_counter_ns()
        self._call(self.solve_client, self._solve_request(sched, wanted, x0),
                   lambda f: self._on_solved(f, k, ctx, wanted, t0))

    def _on_solved(self, fut, k, ctx, wanted, t0):
        dt = time.perf_counter_ns() - t0
        self.busy = False
        resp = fut.result()
        if resp is None or len(resp.controls) != 3:
            self.failed_calls += 1
            out = self.ctl.end(ctx, ctx["pilot_ref"], False)  # hold the inputs
        else:
            self.call_ns.append(dt)
            u, conv = self.inverse.answer(wanted, np.asarray(resp.controls), bool(resp.converged[0]),
                                          np.asarray(resp.residual))
            out = self.ctl.end(ctx, u, conv, dt * 1e-9)
        self._publish(k, out, ctx["x"])
        if self._pending is not None:
            nxt, self._pending = self._pending, None
            self._on_state(nxt)

    # ------------------------------------------------------------------ report
    def summary(self, steps: int | None = None) -> dict:
        """``steps``: count only the answers to states 0 .. steps-1 (the sim's last state,
        published after its last step, is answered too but never flown)."""
        e = np.asarray(self.rate_err[:steps] if steps is not None else self.rate_err) if self.rate_err \
            else np.zeros((0, 3))
        c = np.asarray(self.call_ns, dtype=float) / 1e6
        return {"inverse": self.kind, "surrogate": self.mode, "commands": int(e.shape[0]),
                "states_seen": int(self.states_seen), "skipped_states": int(self.skipped),
                "held_commands_seen": int(self.held_commands),
                "rms_tracking_error": {a: float(np.sqrt(np.mean(e[:, i] ** 2))) if e.size else None
                                       for i, a in enumerate("pqr")},
                "call_ms": {"n": int(c.size), "median": float(np.median(c)) if c.size else None,
                            "p99": float(np.percentile(c, 99)) if c.size else None,
                            "max": float(c.max()) if c.size else None},
                "inverse_not_converged": int(self.not_converged), "failed_calls": int(self.failed_calls),
                "resent_calls": int(self.resent_calls)}

    def _on_done(self, msg):
        if self.reported:
            return
        self.reported = True
        try:
            sim = json.loads(msg.data)
        except ValueError:
            sim = {}
        rep = self.summary(sim.get("steps"))
        rep["sim"] = sim
        if self.report_file:
            with open(self.report_file, "w") as fh:
                fh.write(json.dumps(rep))


def main(args=None):
    """``ros2 run tilt_surrogate ndi_controller`` entry point (``-p embed_surrogate:=true``
    also runs a surrogate node in this process, on the same executor)."""
    from tilt_msgs_py.ros_setup import localhost_default

    localhost_default()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from tilt_msgs_py.ros_setup import _uninterruptible, await_signal_shutdown, make_executor, spin

    rclpy.init(args=args)
    nodes = []
    try:
        node = NDIControllerNode()
        if bool(node.get_parameter("embed_surrogate").value):
            # the surrogate node first (a command-line namespace remap applies to every node
            # of the process), then the controller pointed at wherever it ended up
            from rclpy.parameter import Parameter

            from .surrogate_node import SurrogateNode

            ns = str(node.get_parameter("surrogate_namespace").value).rstrip("/") or "/"
            net_file = str(node.get_parameter("network_file").value)
            node.destroy_node()
            sur = SurrogateNode(namespace=ns, parameter_overrides=[Parameter("network_file", value=net_file)])
            nodes.append(sur)
            node = NDIControllerNode(parameter_overrides=[
                Parameter("surrogate_namespace", value=sur.get_namespace()),
                Parameter("surrogate", value="service")])
        nodes.append(node)
        ex = make_executor()
        for n in nodes:
            ex.add_node(n)
        interrupted = False
        try:
            spin(ex, node.context)
        except KeyboardInterrupt:
            interrupted = True
        except ExternalShutdownException:
            pass
        finally:
            with _uninterruptible():  # a second Ctrl-C does not cut the report short
                if interrupted:  # let rclpy's signal thread finish its shutdown first
                    await_signal_shutdown(node.context)
                if not node.reported and node.report_file:
                    with open(node.report_file, "w") as fh:
                        fh.write(json.dumps(node.summary()))
                ex.shutdown()
    finally:
        for n in nodes:
            try:
                n.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        if rclpy.ok():
            rclpy.try_shutdown()


if __name__ == "__main__":
    main()
