"""The XV-15 tiltrotor model of the paper's section 2.1 as a plant.

>>> from tilt_model.xv15 import XV15Plant, trim
>>> t = trim(60.0, 30.0)            # level flight, 60 m/s, nacelle 30 deg
>>> XV15Plant().evaluate(t.inputs[None])   # ~ zero accelerations
"""
from .model import (  # noqa: F401
    CONTROL_NAMES,
    OUTPUT_NAMES,
    STATE_NAMES,
    XV15Plant,
    evaluate_full,
    rotor_thrust_breakdown,
)
from .trim import TrimResult, corridor, paper_corridor_sweep, trim, trim_sweep  # noqa: F401

__all__ = ["XV15Plant", "trim", "trim_sweep", "corridor", "paper_corridor_sweep", "TrimResult", "rotor_thrust_breakdown",
           "evaluate_full", "STATE_NAMES", "CONTROL_NAMES", "OUTPUT_NAMES"]
