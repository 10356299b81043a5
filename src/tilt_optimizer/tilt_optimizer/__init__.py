"""tilt_optimizer: DPSORK (eqs. 19-21), the sample-pattern problem (eq. 17), baselines,
cases, the ``tiltrotor`` command line and the launcher.

ROS-free; the ROS node lives in :mod:`tilt_optimizer.optimizer_node`.
"""
__version__ = "0.1.0"

from .dpsork import SwarmResult, SwarmState, dpsork, pso  # noqa: E402,F401
