"""ROS 2 model node: serves the suite's plants (the "true" models) as a service.

Services
    ``evaluate_model`` (tilt_interfaces/srv/EvaluateModel): evaluate a plant, or a case's
    plant, at a batch of N points. Bad requests (unknown plant, wrong column count or
    names, NaN, out-of-range inputs, oversized batch) are answered ``success=false`` with
    an error naming the problem; the node keeps serving.
Topics (published)
    ``model_batches`` (tilt_interfaces/msg/ModelBatch): every answered batch.
Parameters
    ``plants`` (string[], default []): names this node serves; empty = every plant of
    ``tilt_model.plant_names()`` (the benchmark fields, ``xv15`` and its paper slices).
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
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from tilt_interfaces.msg import ModelBatch
from tilt_interfaces.srv import EvaluateModel

from tilt_model import get_plant, plant_names
from tilt_model.plant import Plant, PlantError
from tilt_msgs_py import conversions as cv
from tilt_msgs_py.ros_setup import spin_node

__all__ = ["ModelNode", "main", "resolve_plant"]


def resolve_plant(name: str) -> Plant:
    """The plant ``name`` (``tilt_model.get_plant``: the benchmark fields, ``xv15`` and the
    paper's XV-15 slices such as ``xv15-early``); :class:`PlantError` when unknown."""
    return get_plant(name)


class ModelNode(Node):
    """Thin rclpy node around :func:`resolve_plant` plants."""

    def __init__(self, node_name: str = "model_node", **kwargs):
        super().__init__(node_name, **kwargs)
        self.declare_parameter(
            "plants", [],
            # dynamic typing: an empty list would otherwise fix the type to BYTE_ARRAY
            ParameterDescriptor(dynamic_typing=True,
                                description="string[]: plant or case names served; empty = all known"),
        )
        self.declare_parameter("max_batch", 100_000,
                               ParameterDescriptor(description="largest number of points (rows) per request"))
        self.declare_parameter("check_bounds", True,
                               ParameterDescriptor(description="refuse inputs outside the plant's ranges"))
        self.declare_parameter("publish_batches", True,
                               ParameterDescriptor(description="publish every answered batch on model_batches"))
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
    def allowed_plants(self) -> list[str]:
        value = self.get_parameter("plants").value
        if value is None or isinstance(value, (bytes, bytearray)):
            return []
        if isinstance(value, str):
            value = value.split(",")
        return [str(p).strip() for p in value if str(p).strip()]

    def plant(self, name: str) -> Plant:
        """The (cached) plant for ``name``, checking the ``plants`` parameter."""
        allowed = self.allowed_plants()
        if allowed and name not in allowed:
            raise PlantError(f"plant {name!r} is not served by this node; it serves {allowed}")
        with self._lock:
            if name not in self._plants:
                self._plants[name] = resolve_plant(name)
            return self._plants[name]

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
            if X.shape[1] != plant.input_dim:
                return self._refuse(
                    resp,
                    f"plant {plant.name!r} takes {plant.input_dim} input columns "
                    f"({', '.join(plant.input_names)}), the request has cols={X.shape[1]}",
                )
            if names:
                if sorted(names) != sorted(plant.input_names) or len(set(names)) != len(names):
                    return self._refuse(
                        resp, f"input names {names} do not match plant {plant.name!r} inputs {plant.input_names}"
                    )
                if names != plant.input_names:
                    X = X[:, [names.index(n) for n in plant.input_names]]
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
