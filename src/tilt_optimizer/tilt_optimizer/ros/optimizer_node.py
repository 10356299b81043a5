"""ROS 2 optimizer node: runs optimizer cases with the ROS model service as the true model.

Services
    ``run_case`` (tilt_interfaces/srv/RunCase): run ``tilt_optimizer.run.runner.run_case`` for
    a case and seed, with a :class:`~tilt_optimizer.ros.ros_client.RosModelPlant` (calls of
    ``evaluate_model`` on the model node(s)) for every true-value query. Options
    (``options_json``) are run_case's keyword overrides: samples, particles, generations,
    step, random_draws, baselines, width, method, polish, figures, write, record (baselines,
    figures, write and record true or false; the sizes and polish whole numbers; step a
    number).
Topics (published)
    ``run_config`` (tilt_interfaces/msg/RunConfig): at the start of every run (request
    and model client settings as JSON).
    ``optimizer_progress`` (tilt_interfaces/msg/OptimizerProgress): every generation.
    ``run_result`` (tilt_interfaces/msg/RunResult): at the end of every run.
Parameters
    ``model_namespaces`` (string[], default [""]): namespaces of the model nodes; a batch
    is split over all of them. ``model_service`` (default "evaluate_model").
    ``model_plant`` (default ""): plant name sent to the model node; "" = the case plant's
    name when it is a registered plant, else the case name.
    ``model_timeout`` (s, default 30.0) and ``model_retries`` (default 3): per call.
    ``out_dir`` (default ""): parent folder of run folders when a request gives none
    ("" = run_case's default ``runs/``).

Threading: a run blocks the ``run_case`` callback for its whole length; the model client
has its own node and spin thread, so the calls it makes meanwhile are answered whatever
executor spins this node. ``main`` uses a MultiThreadedExecutor so parameters and other
services stay responsive during a run; one run at a time (a second request waits).
"""
from __future__ import annotations

import json
import math
import os
import threading
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from tilt_interfaces.msg import OptimizerProgress, RunConfig, RunResult
from tilt_interfaces.srv import RunCase

from tilt_msgs_py import conversions as cv
from tilt_msgs_py.jsonutil import dumps, to_jsonable
from tilt_msgs_py.ros_setup import guard_parameters, spin_node

from .ros_client import RosModelPlant

__all__ = ["OptimizerNode", "RunCancelled", "main", "RUN_OPTIONS"]


def _parameter_error(name: str, value) -> str:
    """Why a value of one of the node's parameters cannot work ("" when it can)."""
    if name == "model_timeout" and not (isinstance(value, (int, float)) and 0.0 < float(value) <= 3600.0):
        return f"model_timeout must be a number of seconds in (0, 3600], got {value!r}"
    if name == "model_retries" and not (isinstance(value, int) and 0 <= value <= 100):
        return f"model_retries must be a whole number 0..100, got {value!r}"
    if name in {p for p, _ in LIMITS.values()} and not (isinstance(value, int) and value >= 1):
        return f"{name} must be a whole number >= 1, got {value!r}"
    if name == "model_namespaces" and not (value is None or isinstance(value, str)
                                           or (isinstance(value, (list, tuple))
                                               and all(isinstance(v, str) for v in value))):
        return f"model_namespaces must be a string array (or a comma string), got {value!r}"
    if name == "out_dir" and value:
        path = Path(str(value))
        parent = next((q for q in [path, *path.parents] if q.exists()), None)
        if path.exists() and not path.is_dir():
            return f"out_dir {value!r} exists and is not a folder"
        if parent is not None and not os.access(parent, os.W_OK):
            return f"out_dir {value!r} cannot be made or written (no write access to {str(parent)!r})"
    return ""


class RunCancelled(RuntimeError):
    """The node was shut down while a case was running (the record keeps what was done)."""

#: run_case keyword arguments a RunCase request may set through options_json
RUN_OPTIONS = ("samples", "particles", "generations", "step", "random_draws", "baselines", "width", "method",
               "polish", "figures", "write", "record")
#: size limits a request must stay within (parameters max_samples, max_particles, max_generations)
LIMITS = {"samples": ("max_samples", 500), "particles": ("max_particles", 200),
          "generations": ("max_generations", 2000), "random_draws": ("max_random_draws", 1000)}


class OptimizerNode(Node):
    def __init__(self, node_name: str = "optimizer_node", **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameter("model_namespaces", [""], ParameterDescriptor(
            dynamic_typing=True, description="string[]: namespaces of the model nodes; a batch is split over all"))
        self.declare_parameter("model_service", "evaluate_model",
                               ParameterDescriptor(description="model service name within each namespace"))
        self.declare_parameter("model_plant", "",
                               ParameterDescriptor(description="plant name sent to the model node; '' = the case's plant (or case) name"))
        self.declare_parameter("model_timeout", 30.0, ParameterDescriptor(description="s per model call attempt"))
        self.declare_parameter("model_retries", 3, ParameterDescriptor(description="retries per model call"))
        self.declare_parameter("out_dir", "", ParameterDescriptor(
            description="parent folder of run folders ('' = runs/ in the working folder); a request's "
                        "out_dir must lie inside it, and an existing non-empty folder is never overwritten"))
        for param, default in LIMITS.values():
            self.declare_parameter(param, default, ParameterDescriptor(description=f"largest {param[4:]} a request may ask for"))
        guard_parameters(self, ("model_namespaces", "model_timeout", "model_retries", "out_dir",
                                *(p for p, _ in LIMITS.values())), _parameter_error)
        self.progress_pub = self.create_publisher(OptimizerProgress, "optimizer_progress", 100)
        # latched, so a recorder that joins late still gets the run's configuration
        self.config_pub = self.create_publisher(RunConfig, "run_config", QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        # latched too: the launcher takes a run's result from here when the run_case
        # response itself was lost (a reply sent before DDS matched the caller's reader)
        self.result_pub = self.create_publisher(RunResult, "run_result", QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._run_lock = threading.Lock()
        # A shutdown (Ctrl-C, SIGTERM, rclpy.shutdown) stops a running case at its next
        # generation instead of leaving the executor waiting for the whole run.
        self._stop = threading.Event()
        self.context.on_shutdown(self._stop.set)
        self.srv = self.create_service(RunCase, "run_case", self._on_run_case,
                                       callback_group=MutuallyExclusiveCallbackGroup())
        self.get_logger().info(f"run_case ready; model service {self.model_services()}")

    # -- parameters -----------------------------------------------------------------------
    def model_namespaces(self) -> list[str]:
        v = self.get_parameter("model_namespaces").value
        if v is None or isinstance(v, (bytes, bytearray)):
            return [""]
        if isinstance(v, str):
            v = v.split(",")
        out = [str(s).strip() for s in v]
        return out or [""]

    def model_services(self) -> list[str]:
        from .ros_client import _ns_service

        svc = str(self.get_parameter("model_service").value)
        return [_ns_service(ns, svc) for ns in self.model_namespaces()]

    def make_model(self, case) -> RosModelPlant:
        template = case.plant()
        name = str(self.get_parameter("model_plant").value)
        if not name:
            # a registered plant by its own name (any model node knows it); else the case
            # name (the model node then builds the case's plant, e.g. an XV-15 slice)
            from tilt_model import plant_names

            name = template.name if template.name in plant_names() else case.name
        return RosModelPlant(
            name, template=template, context=self.context,
            namespaces=self.model_namespaces(), service=str(self.get_parameter("model_service").value),
            timeout=float(self.get_parameter("model_timeout").value),
            retries=int(self.get_parameter("model_retries").value),
            node_name=f"{self.get_name()}_model_client",
        )

    # -- service ----------------------------------------------------------------------------
    def _progress(self, case_name: str, seed: int, plant):
        def cb(gen: int, info: dict):
            if self._stop.is_set() or not self.context.ok():
                raise RunCancelled("the optimizer node is shutting down")
            try:
                self.progress_pub.publish(cv.optimizer_progress(
                    case_name, gen, elite_fitness=float(info.get("elite_mse", math.nan)),
                    mean_fitness=float(info.get("mean_mse", math.nan)),
                    elite_pattern=info.get("elite_pattern"), input_names=plant.input_names,
                    input_units=[v.unit for v in plant.inputs], evaluations=int(info.get("evaluations", 0)),
                    wall_time=float(info.get("wall_s", 0.0)), seed=seed,
                ))
            except Exception as exc:  # noqa: BLE001 - a progress report never stops a run
                self.get_logger().warning(f"could not publish progress: {exc}")
        return cb

    def _on_run_case(self, req, resp):
        with self._run_lock:
            return self._run(req, resp)

    def _run(self, req, resp):
        from tilt_optimizer.experiments.cases import resolve_case
        from tilt_optimizer.run.runner import run_case
        from tilt_optimizer.run.settings import OUTPUT_OPTIONS, RunOutput, RunSettings

        case_name, seed = str(req.case_name), int(req.seed)
        try:
            options = json.loads(req.options_json) if req.options_json.strip() else {}
            if not isinstance(options, dict):
                raise ValueError("options_json must be a JSON object")
            unknown = sorted(set(options) - set(RUN_OPTIONS))
            if unknown:
                raise ValueError(f"unknown option(s) {unknown}; allowed are {list(RUN_OPTIONS)}")
            for key in ("baselines", *OUTPUT_OPTIONS):
                if key in options and not isinstance(options[key], bool):
                    raise ValueError(f"{key} must be true or false, got {options[key]!r}")
            if "step" in options and (isinstance(options["step"], bool)
                                      or not isinstance(options["step"], (int, float))):
                raise ValueError(f"step must be a number, got {options['step']!r}")
            for key in ("width", "method"):
                if key in options and not isinstance(options[key], str):
                    raise ValueError(f"{key} must be a string, got {options[key]!r}")
            for key, (param, _) in LIMITS.items():
                limit = int(self.get_parameter(param).value)
                v = options.get(key)
                if key in options and not (isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= limit):
                    raise ValueError(f"{key} must be a whole number from 1 to {limit} (parameter {param}), "
                                     f"got {options[key]!r}")
            if "polish" in options:  # evaluations, at most a whole swarm at the node's limits
                cap = int(self.get_parameter("max_particles").value) * int(self.get_parameter("max_generations").value)
                v = options["polish"]
                if not (isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= cap):
                    raise ValueError(f"polish must be a whole number of evaluations from 0 to {cap} "
                                     f"(max_particles x max_generations), got {v!r}")
            case = resolve_case(case_name, plant_spec=False)  # never a module named by a request
            settings = RunSettings.resolve(case, seed=seed, **{k: v for k, v in options.items()
                                                               if k not in OUTPUT_OPTIONS})
            case = settings.case
            out_dir = self._run_dir(str(req.out_dir), case.name, seed)
        except Exception as exc:  # noqa: BLE001
            return self._fail(resp, f"bad request: {exc}")
        self.get_logger().info(f"run_case {case_name} seed={seed} options={options}")
        try:
            model = self.make_model(case)
        except Exception as exc:  # noqa: BLE001
            return self._fail(resp, f"cannot create the model client: {exc}")
        self.config_pub.publish(cv.json_message(RunConfig, to_jsonable({
            "case": case.name, "seed": seed, "options": options, "out_dir": out_dir,
            "model_plant": model.plant_name, "model_services": model.service_names,
            "model_timeout_s": model.timeout, "model_retries": model.retries,
        })))
        try:
            output = RunOutput(folder=out_dir, **{k: v for k, v in options.items() if k in OUTPUT_OPTIONS})
            report = run_case(settings, output, model=model,
                              progress=self._progress(case.name, seed, model)).to_dict()
        except Exception as exc:  # noqa: BLE001 - a failed run is an answer, not a crash
            return self._fail(resp, f"run failed: {type(exc).__name__}: {exc}")
        finally:
            model.close()
        resp.success = True
        resp.error = ""
        resp.report_json = dumps(report)
        resp.run_dir = str(report.get("run_dir") or "")
        self.result_pub.publish(cv.json_message(RunResult, resp.report_json, success=True, error="",
                                                run_dir=resp.run_dir))
        self.get_logger().info(f"run_case {case_name} done: mse={report.get('optimized', {}).get('mse')}")
        return resp

    def _run_dir(self, requested: str, case_name: str, seed: int) -> str:
        """The run folder: inside the node's ``out_dir`` (default ``runs/``), never elsewhere."""
        from datetime import datetime

        base = Path(str(self.get_parameter("out_dir").value) or "runs").resolve()
        if not requested:
            stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
            return str(base / f"{case_name}_seed{seed}_{stamp}")
        path = Path(requested)
        path = (path if path.is_absolute() else base / path).resolve()
        if path != base and base not in path.parents:
            raise ValueError(f"out_dir {requested!r} is outside the node's out_dir {str(base)!r}")
        return str(path)

    def _fail(self, resp, error: str):
        self.get_logger().error(error)
        resp.success = False
        resp.error = error
        resp.report_json = ""
        resp.run_dir = ""
        try:
            self.result_pub.publish(cv.json_message(RunResult, "", success=False, error=error, run_dir=""))
        except Exception:  # noqa: BLE001
            pass
        return resp


def main(args=None):
    """``ros2 run tilt_optimizer optimizer_node`` entry point."""
    spin_node(OptimizerNode, args, threads=4)

if __name__ == "__main__":
    main()
