"""A surrogate stand-in that does no work: the transport floor of the loop's service call.

    python bench/null_surrogate.py --ros-args -r __ns:=/ns/surrogate

Serves ``solve_inverse`` and ``predict_forward`` (tilt_interfaces) with the same message
types as ``surrogate_node``, but answers at once: ``solve_inverse`` returns the request's
initial guess as the controls (converged, zero residual), ``predict_forward`` zeros. So a
round trip through it is everything the loop's surrogate call costs except the inverse
itself: rclpy and Fast DDS on both sides, the request and answer messages, two process
wake-ups. ``bench/bench_loop.py --layouts null`` flies the loop against it (the
controller's pilot inputs then stay at their starting guesses while its collective loop
still closes, so the aircraft drifts: that layout's tracking figures mean nothing, only
its call latency does). Not a product node: it lives in bench/.
"""
from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
for _pkg in ("tilt_msgs_py",):
    _p = str(REPO / "src" / _pkg)
    if _p not in sys.path:
        sys.path.append(_p)


def make_node():
    from rclpy.node import Node
    from tilt_interfaces.srv import PredictForward, SolveInverse

    class NullSurrogate(Node):
        def __init__(self):
            super().__init__("null_surrogate")
            self.create_service(SolveInverse, "solve_inverse", self._on_inverse)
            self.create_service(PredictForward, "predict_forward", self._on_predict)

        @staticmethod
        def _on_inverse(req, resp):
            m = len(req.free_inputs)
            resp.rows = req.rows
            resp.free_inputs = list(req.free_inputs)
            resp.controls = list(req.initial_guess) or [0.0] * (m * req.rows)
            resp.saturated = [False] * (m * req.rows)
            resp.wanted_names = list(req.wanted_names)
            resp.residual = [0.0] * len(req.wanted)
            resp.converged = [True] * req.rows
            resp.success = True
            return resp

        @staticmethod
        def _on_predict(req, resp):
            resp.success = True
            resp.rows, resp.cols = req.rows, 3
            resp.outputs = [0.0] * (3 * req.rows)
            return resp

    return NullSurrogate()


def main(args=None) -> None:
    from tilt_msgs_py.ros_setup import spin_node

    spin_node(make_node, args)


if __name__ == "__main__":
    main()
