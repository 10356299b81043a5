"""The launcher: the three nodes wired together, a case run end to end, a clean shutdown.

    tiltrotor launch CASE --seed S [--in-process] [--model-nodes K] [--json]

Separate-process mode (default) starts the model, optimizer and surrogate nodes as their
own processes (``ros2 run PKG EXE`` where ros2cli exists, else the same console scripts
directly), waits for their services, asks the optimizer node's ``run_case`` to run the
case (the optimizer gets every true value from the model node's ``evaluate_model``), then
points the surrogate node's ``network_file`` parameter at the new network and checks one
``predict_forward`` against the network file, and finally stops every process (SIGINT,
then SIGTERM, then SIGKILL). ``--in-process`` puts the same three nodes in one
MultiThreadedExecutor in this process. The JSON report has the keys of
``tiltrotor optimize``, plus ``launch``.

DDS stays on this machine: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the caller
set it, and a ``ROS_DOMAIN_ID`` of its own (1 + pid % 100) unless the caller set one.
Each launch puts its nodes in a namespace of its own (``/tilt_<pid>_<n>``, or
``--namespace``), so two launches on one domain never answer each other's requests; a
namespace that already holds an optimizer node is refused at once.

Lost replies: DDS may drop a service reply sent before the server matched the caller's
reader (likelier on a busy machine). The idempotent calls (``set_parameters``,
``predict_forward``) are sent again when 10 s pass without an answer, three sends in all;
for ``run_case`` the launcher also listens to the optimizer's latched ``run_result`` topic and takes the result
from there when the reply has not come 5 s after it. Services get 120 s to appear.

Stopping: SIGINT, SIGTERM and SIGHUP all stop the launch cleanly (every node it started
is stopped: SIGINT, then SIGTERM, then SIGKILL); the nodes are also told to terminate if
the launcher itself dies without cleaning up (Linux parent-death signal).
"""
from __future__ import annotations

import json
import math
import signal
import threading
import time
from pathlib import Path

import numpy as np

from tilt_msgs_py.jsonutil import dumps

from .procs import LaunchInterrupted, default_namespace  # noqa: F401  (re-exported)
from .procs import Processes as _Processes
from .procs import check_namespace as _check_namespace
from .procs import install_stop_signals as _install_stop_signals
from .procs import log as _log
from .procs import node_command as _node_command
from .procs import ros_env as _ros_env

__all__ = ["launch", "register", "NODES"]

#: how long the launcher waits for every node's services (s); starting several Python
#: nodes at once on a busy 2-core machine can take tens of seconds
SERVICE_WAIT_S = 120.0

#: (package, executable, node name) of the suite's nodes
NODES = (("tilt_model", "model_node", "model_node"),
         ("tilt_optimizer", "optimizer_node", "optimizer_node"),
         ("tilt_surrogate", "surrogate_node", "surrogate_node"))


def _watch_graph(node, wait_s: float, clash) -> None:
    """Poll the ROS graph seen by ``node`` for ``wait_s``: ``clash(names)`` (names: a list of
    (namespace, node name)) returns a refusal, raised as RuntimeError, or ""."""
    end = time.monotonic() + wait_s
    while True:
        why = clash([(n_ns.rstrip("/"), name) for name, n_ns in node.get_node_names_and_namespaces()])
        if why:
            raise RuntimeError(why)
        if time.monotonic() > end:
            return
        time.sleep(0.1)


_SUITE_NODES = {n for _, _, n in NODES}


def _refuse_duplicates(node, ns: str, model_namespaces, wait_s: float = 1.0) -> None:
    """After this launch's nodes are up: two nodes of one name in one namespace mean another
    launch holds it (its nodes were not yet discovered when :func:`_refuse_taken` looked)."""
    def clash(names):
        twice = sorted({f"{a}/{b}" for a, b in names if names.count((a, b)) > 1
                        and b in _SUITE_NODES and (a == ns or a in model_namespaces)})
        return twice and (f"namespace {ns} is already in use: {', '.join(twice)} run twice (another "
                          "launch?); choose another --namespace")

    _watch_graph(node, wait_s, clash)


def _refuse_taken(ctx, ns: str, wait_s: float = 3.5) -> None:
    """Refuse at once when ``ns`` already holds a node of the suite (another launch). The
    probe waits ``wait_s``: a participant that has run for a while may be seen only at its
    next periodic announcement (Fast DDS: every 3 s; measured in session 9: a node running
    2.5 s was seen after 2.9 s, so the earlier 2 s missed it)."""
    from rclpy.node import Node

    def clash(names):
        taken = sorted(f"{a}/{b}" for a, b in names if a == ns and b in _SUITE_NODES)
        return taken and (f"namespace {ns} is already in use by {', '.join(taken)} (another launch?); "
                          "choose another --namespace")

    probe = Node("tilt_launch_probe", context=ctx)
    try:
        _watch_graph(probe, wait_s, clash)
    finally:
        probe.destroy_node()


def _call(executor_spin_ok, client, request, timeout_s: float, what: str, *, attempts: int = 1,
          fallback=None):
    """One service call, waited for at most ``timeout_s`` per attempt.

    ``attempts`` > 1 is for idempotent requests: an unanswered call is sent again, ``attempts``
    sends in all (DDS can drop a reply sent before the server matched this client's reader;
    a busy machine makes that likelier). ``fallback(final)`` may return the answer by
    another way (the latched ``run_result`` topic for ``run_case``); it is asked while
    waiting, and once more at the deadline with ``final=True``.
    """
    for attempt in range(1, attempts + 1):
        future = client.call_async(request)
        deadline = time.monotonic() + timeout_s
        while not future.done():
            got = fallback(False) if fallback is not None else None
            if got is None and time.monotonic() > deadline:
                got = fallback(True) if fallback is not None else None
                if got is None:
                    client.remove_pending_request(future)
                    break
            if got is not None:
                client.remove_pending_request(future)
                return got
            executor_spin_ok()
            time.sleep(0.01)
        else:
            return future.result()
    raise TimeoutError(f"{what}: no answer within {timeout_s:.0f} s"
                       + (f" ({attempts} attempts)" if attempts > 1 else ""))


class _LatchedResult:
    """The optimizer's ``run_result`` messages (reliable, transient local), so a run whose
    ``run_case`` reply is lost still ends with its result: taken once the reply has not
    come ``grace_s`` after the result was published. Only a message that arrived after
    :meth:`expect` and is of the expected run (its report's case and seed, its run folder's
    name when one was asked for) counts; a latched result of an earlier run does not."""

    def __init__(self, node, grace_s: float = 5.0):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from tilt_interfaces.msg import RunResult

        self.grace_s = grace_s
        self._got = None
        self._at = 0.0
        self._since = math.inf
        self._want = None
        self._lock = threading.Lock()
        node.create_subscription(RunResult, "run_result", self._on_result, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))

    def expect(self, case: str, seed: int, run_name: str = "") -> None:
        """From now on, a result of this run counts (call just before sending the request)."""
        with self._lock:
            self._want, self._since, self._got = (str(case), int(seed), str(run_name)), time.monotonic(), None

    def _ours(self, msg) -> bool:
        if not msg.success:
            return True  # a failure carries no report; it came after our request (see _on_result)
        case, seed, run_name = self._want
        if run_name and Path(str(msg.run_dir)).name != run_name:
            return False
        try:
            rep = json.loads(msg.json)
        except ValueError:
            return False
        return isinstance(rep, dict) and rep.get("case") == case and rep.get("seed") == seed

    def _on_result(self, msg):
        now = time.monotonic()
        with self._lock:
            if self._want is not None and now >= self._since and self._ours(msg):
                self._got, self._at = msg, now

    def response(self, final: bool = False):
        """A ``RunCase`` response built from the latched result, or None (none yet, or
        within the grace time unless ``final``)."""
        from tilt_interfaces.srv import RunCase

        with self._lock:
            msg, at = self._got, self._at
        if msg is None or (not final and time.monotonic() - at < self.grace_s):
            return None
        resp = RunCase.Response()
        resp.success, resp.error = bool(msg.success), str(msg.error)
        resp.report_json, resp.run_dir = str(msg.json), str(msg.run_dir)
        _log("the run_case reply did not come; its result was taken from the latched run_result topic",
             False)
        return resp


def launch(case: str, *, seed: int = 0, in_process: bool = False, model_nodes: int = 1, options: dict | None = None,
           out_dir=None, timeout_s: float = 900.0, quiet: bool = False, namespace: str | None = None) -> dict:
    """Run ``case`` through the node suite; returns the optimizer's report plus ``launch``.

    ``namespace``: where the launch's nodes live (default: one of its own,
    :func:`default_namespace`); refused at once if it already holds an optimizer node.
    """
    old_handlers = _install_stop_signals()
    try:
        return _launch(case, seed=seed, in_process=in_process, model_nodes=model_nodes, options=options,
                       out_dir=out_dir, timeout_s=timeout_s, quiet=quiet, namespace=namespace)
    finally:
        for sig, h in old_handlers.items():
            signal.signal(sig, h)


def _check_before_start(case, seed: int, options: dict, out_dir) -> None:
    """What the optimizer node would refuse only after every node is up: the run's
    settings (as the node resolves them, the plant's inputs taken from the case)."""
    from tilt_optimizer.run.settings import OUTPUT_OPTIONS, RunSettings

    settings = RunSettings.resolve(case, seed=seed, **{k: v for k, v in options.items()
                                                       if k not in OUTPUT_OPTIONS})
    settings.check(input_dim=len(case.grid_shape))


def _make_out_dir(out_dir) -> None:
    """The --out folder, made before the nodes start (the optimizer node would make it): one
    that cannot be made or written is refused, naming why."""
    import os

    if out_dir is not None:
        try:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            writable = os.access(out_dir, os.W_OK | os.X_OK)
        except OSError as exc:
            raise ValueError(f"--out {out_dir} cannot be made: {exc.strerror or exc}") from None
        if not writable:
            raise ValueError(f"--out {out_dir} is not a folder this process can write in")


def _launch(case, *, seed, in_process, model_nodes, options, out_dir, timeout_s, quiet, namespace) -> dict:
    from tilt_msgs_py.ros_setup import localhost_default

    env = _ros_env()
    localhost_default()  # (_ros_env did it already; DDS stays on this host before rclpy.init)
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rcl_interfaces.srv import SetParameters
    from tilt_interfaces.srv import PredictForward, RunCase

    from tilt_msgs_py import conversions as cv
    from tilt_surrogate.rbf import RBFNetwork

    from tilt_optimizer.experiments.cases import resolve_case

    resolved = resolve_case(case, plant_spec=False)  # an unknown case fails here, before any process starts
    if model_nodes < 1:
        raise ValueError("--model-nodes must be at least 1")
    _check_before_start(resolved, seed, options or {}, out_dir)
    ns = _check_namespace(namespace) if namespace else default_namespace()
    namespaces = [ns] if model_nodes == 1 else [f"{ns}/model{i}" for i in range(model_nodes)]
    # The optimizer node writes only inside its out_dir parameter: make that the run
    # folder's parent, and ask for the folder by name.
    runs_base = str(Path(out_dir).resolve().parent) if out_dir else str(Path("runs").resolve())
    run_name = Path(out_dir).name if out_dir else ""
    t0 = time.perf_counter()
    ctx = Context()
    stopping = threading.Event()  # set by the clean-up: errors of the spin thread after it are a stop
    rclpy.init(context=ctx)
    executor = MultiThreadedExecutor(num_threads=6, context=ctx)
    procs = None
    local_nodes = []
    spin_thread = None
    try:
        if namespace:  # the default namespace is this launch's own; a chosen one may be taken
            _refuse_taken(ctx, ns)
        _make_out_dir(out_dir)
        if in_process:
            from tilt_model.model_node import ModelNode
            from tilt_surrogate.surrogate_node import SurrogateNode

            from tilt_optimizer.ros.optimizer_node import OptimizerNode

            for mns in namespaces:
                local_nodes.append(ModelNode(context=ctx, namespace=mns))
            local_nodes.append(OptimizerNode(context=ctx, namespace=ns, parameter_overrides=[
                Parameter("model_namespaces", value=namespaces), Parameter("out_dir", value=runs_base)]))
            surrogate = SurrogateNode(context=ctx, namespace=ns)
            local_nodes.append(surrogate)
            for n in local_nodes:
                executor.add_node(n)
            mode = "in-process"
        else:
            procs = _Processes(Path("build") / "launch_logs" / ns.strip("/").replace("/", "_"), quiet)
            for mns in namespaces:
                procs.start(_model_node_name(ns, mns),
                            _node_command("tilt_model", "model_node", ["-r", f"__ns:={mns}"]), env, group="model")
            procs.start("optimizer_node", _node_command(
                "tilt_optimizer", "optimizer_node", ["-r", f"__ns:={ns}",
                                                     "-p", f"model_namespaces:={json.dumps(namespaces)}",
                                                     "-p", f"out_dir:={json.dumps(runs_base)}"]), env)
            procs.start("surrogate_node", _node_command("tilt_surrogate", "surrogate_node", ["-r", f"__ns:={ns}"]),
                        env)
            mode = "processes"
        client_node = Node("tilt_launcher", namespace=ns, context=ctx)
        if not quiet:
            from tilt_interfaces.msg import OptimizerProgress

            total = int((options or {}).get("generations") or resolved.generations)
            every = max(1, total // 10)

            def show(msg):
                if int(msg.seed) != int(seed) or msg.case_name != resolved.name:
                    return  # another run's progress (a clashing launch): not this one's
                g = int(msg.generation)
                if g == 1 or g % every == 0 or g == total:
                    _log(f"  generation {g:4d}/{total}  elite MSE {msg.elite_fitness:.4e}  "
                         f"{msg.wall_time:6.2f} s  (from optimizer_progress)", quiet)

            client_node.create_subscription(OptimizerProgress, "optimizer_progress", show, 100)
        latched = _LatchedResult(client_node)
        executor.add_node(client_node)
        def spin():
            try:
                executor.spin()
            except Exception:  # noqa: BLE001 - the clean-up destroying nodes under a wait is a stop
                if not stopping.is_set():
                    raise

        spin_thread = threading.Thread(target=spin, daemon=True)
        spin_thread.start()
        run_cli = client_node.create_client(RunCase, "run_case")
        pred_cli = client_node.create_client(PredictForward, "predict_forward")
        param_cli = client_node.create_client(SetParameters, f"{ns}/surrogate_node/set_parameters")
        from tilt_interfaces.srv import EvaluateModel

        model_clis = [(client_node.create_client(EvaluateModel, f"{mns}/evaluate_model"), _model_node_name(ns, mns))
                      for mns in namespaces]
        deadline = time.monotonic() + SERVICE_WAIT_S
        for cli, node_name in [(run_cli, None), (pred_cli, None), (param_cli, None), *model_clis]:
            while not cli.wait_for_service(timeout_sec=0.5):
                if procs is not None:
                    procs.check_alive()
                    if node_name in procs.lost:  # one of several model nodes is gone: not waited for
                        break
                if time.monotonic() > deadline:
                    raise TimeoutError(f"service {cli.srv_name} did not appear within {SERVICE_WAIT_S:.0f} s")
        if namespace:  # discovery may have missed the other launch's nodes before ours started
            _refuse_duplicates(client_node, ns, namespaces)
        _log(f"all services up after {time.perf_counter() - t0:.1f} s ({mode}); running {case} seed {seed}", quiet)

        alive = procs.check_alive if procs is not None else (lambda: None)
        req = RunCase.Request()
        req.case_name, req.seed = case, int(seed)
        req.options_json = json.dumps(options or {})
        req.out_dir = run_name
        t_run = time.perf_counter()
        latched.expect(resolved.name, int(seed), run_name)
        resp = _call(alive, run_cli, req, timeout_s, f"run_case ({ns}/run_case)", fallback=latched.response)
        if not resp.success:
            raise RuntimeError(f"the optimizer node reported: {resp.error}")
        report = json.loads(resp.report_json)
        run_wall = time.perf_counter() - t_run
        check = {}
        if resp.run_dir and (Path(resp.run_dir) / "network.json").exists():
            net_file = str(Path(resp.run_dir).resolve() / "network.json")
            preq = SetParameters.Request()
            preq.parameters = [Parameter("network_file", value=net_file).to_parameter_msg()]
            presp = _call(alive, param_cli, preq, 10.0, "set network_file", attempts=3)
            if not presp.results[0].successful:
                raise RuntimeError(f"the surrogate node refused the network: {presp.results[0].reason}")
            net = RBFNetwork.load(net_file)
            X = np.asarray(report["optimized"]["pattern"], dtype=float)
            fresp = _call(alive, pred_cli, cv.predict_request(X, net.input_names), 10.0, "predict_forward",
                          attempts=3)
            if not fresp.success:
                raise RuntimeError(f"predict_forward failed: {fresp.error}")
            Y, _ = cv.predict_response_to_arrays(fresp)
            check = {"network_file": net_file, "points": int(X.shape[0]),
                     "max_abs_diff_vs_core": float(np.max(np.abs(Y - net.predict(X))))}
            _log(f"surrogate node serves {net_file}: |node - core| = {check['max_abs_diff_vs_core']:.1e}", quiet)
        if procs is not None:  # a model node lost after the last poll is listed too
            try:
                procs.check_alive()
            except RuntimeError:
                pass  # the run is done; the exit codes are logged at the stop
        report["launch"] = {"mode": mode, "namespace": ns, "model_nodes": namespaces, "ros_domain_id": env.get("ROS_DOMAIN_ID"),
                            "discovery_range": env.get("ROS_AUTOMATIC_DISCOVERY_RANGE"),
                            "run_case_wall_s": run_wall, "total_wall_s": time.perf_counter() - t0,
                            "surrogate_check": check,
                            "lost_model_nodes": dict(procs.lost) if procs is not None else {}}
        return report
    finally:
        stopping.set()
        executor.shutdown(timeout_sec=2.0)
        for n in local_nodes:
            n.destroy_node()
        if procs is not None:
            codes = procs.stop()
            _log(f"stopped: {codes}", quiet)
        rclpy.shutdown(context=ctx)


def _model_node_name(ns: str, mns: str) -> str:
    """The process name of the model node in namespace ``mns`` of the launch ``ns``."""
    return f"model_node{mns[len(ns):].replace('/', '_')}"


def _cmd_launch(args) -> int:
    from .common import native_stdout_to_stderr, summary_line

    options = {}
    for key in ("samples", "particles", "generations", "width", "method", "polish"):
        if getattr(args, key) is not None:
            options[key] = getattr(args, key)
    if args.no_figures:
        options["figures"] = False
    if args.out is not None:  # checked before any node starts (the optimizer node checks again)
        out = Path(args.out)
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise ValueError(f"--out {out} " + ("is not a folder" if not out.is_dir() else
                             "already holds files; tiltrotor launch writes a new or empty folder (to continue "
                             "or overwrite a run there use tiltrotor optimize --resume / --force)"))
    with native_stdout_to_stderr():  # DDS messages never mix into the report on stdout
        report = launch(args.case, seed=args.seed, in_process=args.in_process, model_nodes=args.model_nodes,
                        options=options, out_dir=args.out, timeout_s=args.timeout, quiet=args.quiet,
                        namespace=args.namespace)
    if args.json:
        print(dumps(report))
    else:
        print(summary_line(report))
        print(f"launch: {report['launch']['mode']}, {len(report['launch']['model_nodes'])} model node(s), "
              f"{report['launch']['total_wall_s']:.1f} s in all")
    return 0


def register(sub) -> None:
    from .common import METHODS, WIDTH_METHODS, finite_float, folder_name, positive, seed_type

    p = sub.add_parser("launch", help="run a case through the ROS 2 node suite (model, optimizer, surrogate)",
                       description=__doc__.replace("``", "'"),
                       formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    p.add_argument("case", help="case name (see 'tiltrotor cases')")
    p.add_argument("--seed", type=seed_type(), default=0, help="master seed (default 0); same seed, same numbers")
    p.add_argument("--in-process", action="store_true", help="all nodes in one executor in this process")
    p.add_argument("--model-nodes", type=int, default=1, help="spread each generation over K model nodes")
    p.add_argument("--samples", type=positive("--samples"), help="N, samples in the pattern (default: the case's)")
    p.add_argument("--particles", type=positive("--particles"), help="swarm size (default 20)")
    p.add_argument("--generations", type=positive("--generations"), help="generations (default 200)")
    p.add_argument("--width", choices=WIDTH_METHODS, help="width method, as 'tiltrotor optimize --width'")
    p.add_argument("--method", choices=METHODS, help="optimizer, as 'tiltrotor optimize --method'")
    p.add_argument("--polish", type=positive("--polish", low=0), metavar="EVALS",
                   help="final CMA-ES polish evaluations, as 'tiltrotor optimize --polish'")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--out", type=folder_name(), help="run folder (default: runs/<case>_seed<S>_<time>)")
    p.add_argument("--timeout", type=finite_float("--timeout", 0), default=900.0, help="s to wait for the run (default 900)")
    p.add_argument("--namespace", help="ROS namespace of this launch's nodes (default /tilt_<pid>_<n>, "
                                       "so launches on one ROS_DOMAIN_ID never mix)")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_cmd_launch)
