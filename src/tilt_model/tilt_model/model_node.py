"""ROS 2 model node: serves the suite's plants (the "true" models) as a service.

Services
    ``evaluate_model`` (tilt_interfaces/srv/EvaluateModel): evaluate a plant, or a case's
    plant, at a batch of N points. ``plant`` is a plant name (``tilt_model.plant_names()``)
    or the name of a case of tilt_optimizer (``peaks20``: :data:`CASE_PLANTS`). Bad requests (unknown plant, wrong column count or
    names, NaN, out-of-range inputs, oversized batch) are answered ``success=false`` with
    an error naming the problem; the node keeps serving.
Topics (published)
    ``model_batches`` (tilt_interfaces/msg/ModelBatch): every answered batch.
Parameters
    ``plants`` (string[], default []): plant or case names this node serves; empty = every
    plant of ``tilt_model.plant_names()`` (the benchmark fields, ``xv15`` and its paper
    slices) and every case of :data:`CASE_PLANTS`. A string ("peaks,vanderpol") or an empty
    array of another type (``ros2 param set ... plants "[]"``) is taken as that string array.
    ``max_batch`` (int, default 100000): the largest batch (rows) one request may carry.
    ``check_bounds`` (bool, default true): refuse inputs outside the plant's ranges.
    ``publish_batches`` (bool, default true): publish ``model_batches``.

All logic is in the plants (:mod:`tilt_model.plant`); this node only translates messages.
"""
from __future__ import annotations

import threading
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from tilt_interfaces.msg import ModelBatch
from tilt_interfaces.srv import EvaluateModel

from tilt_model import get_plant, plant_names
from tilt_model.plant import Plant, PlantError
from tilt_msgs_py import conversions as cv
from tilt_msgs_py.ros_setup import guard_parameters, spin_node

__all__ = ["ModelNode", "main", "resolve_plant", "plant_name", "CASE_PLANTS"]

#: tilt_optimizer's case names that are not plant names -> the plant (field) of the case
#: (this package sits below tilt_optimizer, so it cannot ask the case registry; every
#: other case is named as its plant: ``vanderpol``, ``xv15-early``, ...).
#: tests/test_ros_defects.py checks this table against tilt_optimizer.cases.
CASE_PLANTS = {"peaks20": "peaks"}


def plant_name(name: str) -> str:
    """The plant name for a plant or case name."""
    return CASE_PLANTS.get(name, name)


def _plant_list(value) -> list[str]:
    """The names of a ``plants`` value, stripped, blanks dropped."""
    return [str(p).strip() for p in (value or []) if str(p).strip()]


def resolve_plant(name: str) -> Plant:
    """The plant ``name`` (``tilt_model.get_plant``: the benchmark fields, ``xv15`` and the
    paper's XV-15 slices such as ``xv15-early``), or a case's plant (``peaks20``: ``peaks``);
    :class:`PlantError` when unknown."""
    try:
        return get_plant(plant_name(name))
    except PlantError as exc:
        raise PlantError(f"{exc}; or a case name: {sorted(CASE_PLANTS)}") from None


def _as_string_array(value) -> list[str] | None:
    """``plants`` given as a comma string or an empty array of another type -> string[];
    None for anything else."""
    if isinstance(value, str):
        return [s.strip() for s in value.split(",") if s.strip()]
    if isinstance(value, (list, tuple, bytes, bytearray)) and len(value) == 0:
        return []
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return [str(v) for v in value]
    return None


class ModelNode(Node):
    """Thin rclpy node around :func:`resolve_plant` plants."""

    def __init__(self, node_name: str = "model_node", **kwargs):
        super().__init__(node_name, **kwargs)
        # A string array, declared by type (a default of [] would make it a byte array).
        # An override given as "peaks" or "[]" (not a string array) is turned into one first.
        overrides = getattr(self, "_parameter_overrides", {})
        if "plants" in overrides:
            fixed = _as_string_array(overrides["plants"].value)
            if fixed is not None:
                overrides["plants"] = Parameter("plants", Parameter.Type.STRING_ARRAY, fixed)
        self.add_pre_set_parameters_callback(self._normalize_plants)
        self.declare_parameter("plants", Parameter.Type.STRING_ARRAY,
                               ParameterDescriptor(description="plant or case names served; empty = all known"))
        if self.get_parameter_or("plants").type_ == Parameter.Type.NOT_SET:
            self.set_parameters([Parameter("plants", Parameter.Type.STRING_ARRAY, [])])
        self.declare_parameter("max_batch", 100_000,
                               ParameterDescriptor(description="largest number of points (rows) per request"))
        self.declare_parameter("check_bounds", True,
                               ParameterDescriptor(description="refuse inputs outside the plant's ranges"))
        self.declare_parameter("publish_batches", True,
                               ParameterDescriptor(description="publish every answered batch on model_batches"))
        guard_parameters(self, ("plants", "max_batch"), self._parameter_error)
        self._plants: dict[str, Plant] = {}
        self._lock = threading.Lock()
        self.n_requests = 0
        self.n_refused = 0
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        self.batch_pub = self.create_publisher(ModelBatch, "model_batches", qos)
        self.srv = self.create_service(EvaluateModel, "evaluate_model", self._on_evaluate)
        allowed = self.allowed_plants()
        self.get_logger().info(
            f"serving evaluate_model for {allowed if allowed else 'all plants ' + str(plant_names())}"
        )

    # -- parameters -------------------------------------------------------------------
    @staticmethod
    def _normalize_plants(params):
        out = []
        for p in params:
            if p.name == "plants" and p.type_ != Parameter.Type.STRING_ARRAY:
                fixed = _as_string_array(p.value)
                if fixed is not None:
                    p = Parameter("plants", Parameter.Type.STRING_ARRAY, fixed)
            out.append(p)
        return out

    @staticmethod
    def _parameter_error(name: str, value) -> str:
        if name == "max_batch" and int(value) < 1:
            return f"max_batch must be at least 1, got {value}"
        if name == "plants":
            known = set(plant_names())
            unknown = [v for v in _plant_list(value) if plant_name(v) not in known]
            if unknown:
                return (f"plants names unknown plant(s) {unknown}; known plants are {sorted(known)} "
                        f"and the cases {sorted(CASE_PLANTS)}")
        return ""

    def allowed_plants(self) -> list[str]:
        return _plant_list(self.get_parameter("plants").value)

    def plant(self, name: str) -> Plant:
        """The (cached) plant for a plant or case ``name``, checking the ``plants`` parameter
        (a case is served where its plant is, and the other way round)."""
        allowed = self.allowed_plants()
        if allowed and plant_name(name) not in {plant_name(a) for a in allowed}:
            raise PlantError(f"plant {name!r} is not served by this node; it serves {allowed}")
        key = plant_name(name)
        with self._lock:
            if key not in self._plants:
                self._plants[key] = resolve_plant(key)
            return self._plants[key]

    # -- service ----------------------------------------------------------------------
    def _refuse(self, resp, error: str):
        self.n_refused += 1
        self.get_logger().warning(f"evaluate_model refused: {error}")
        return cv.error_response(resp, error)

    def _on_evaluate(self, req, resp):
        self.n_requests += 1
        try:
            plant_name = str(req.plant)
            if not plant_name:
                return self._refuse(resp, "no plant named in the request (field 'plant' is empty)")
            max_batch = int(self.get_parameter("max_batch").value)
            if int(req.rows) > max_batch:
                return self._refuse(resp, f"batch of {req.rows} points exceeds max_batch={max_batch}")
            try:
                plant = self.plant(plant_name)
            except PlantError as exc:
                return self._refuse(resp, str(exc))
            try:
                X, names, out_names = cv.request_to_arrays(req)
            except cv.ConversionError as exc:
                return self._refuse(resp, f"malformed request: {exc}")
            try:
                X = cv.columns_by_name(X, names, plant.input_names, what=f"plant {plant.name!r}")
            except cv.ConversionError as exc:
                return self._refuse(resp, str(exc))
            try:
                idx = plant.output_index(out_names or None)
                t0 = time.perf_counter()
                res = plant.evaluate_batch(X, check_bounds=bool(self.get_parameter("check_bounds").value))
                dt = time.perf_counter() - t0
            except PlantError as exc:
                return self._refuse(resp, str(exc))
            Y = res.outputs[:, idx]
            onames = [plant.output_names[i] for i in idx]
            cv.evaluate_response(resp, Y, res.ok, res.messages, onames)
            if self.get_parameter("publish_batches").value:
                self.batch_pub.publish(cv.model_batch(
                    plant_name, plant.input_names, X, onames, Y, res.ok,
                    input_units=[v.unit for v in plant.inputs],
                    output_units=[plant.outputs[i].unit for i in idx], eval_time=dt,
                ))
            return resp
        except Exception as exc:  # noqa: BLE001 - the node keeps serving whatever a plant does
            return self._refuse(resp, f"plant evaluation failed: {type(exc).__name__}: {exc}")


def main(args=None):
    """``ros2 run tilt_model model_node`` entry point."""
    spin_node(ModelNode, args)

if __name__ == "__main__":
    main()
