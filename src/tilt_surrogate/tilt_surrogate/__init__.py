"""tilt_surrogate: the RBF network surrogate (eqs. 15-16), its file format and inverse model.

ROS-free; the ROS node lives in :mod:`tilt_surrogate.surrogate_node`.
"""
from .rbf import (  # noqa: F401
    NetworkFileError,
    NotFittedError,
    RBFNetwork,
    default_max_neurons,
    default_spread,
    fit_batch,
    predict_batch,
)

__version__ = "0.1.0"
