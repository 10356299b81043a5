"""One JSON convention for every report, record and message of the suite.

numpy scalars and arrays become Python numbers and lists, paths become strings, and a
non-finite float (NaN, inf) becomes ``null``: JSON has no NaN, and ``json.dumps``'s
``NaN``/``Infinity`` tokens are rejected by strict readers (jq, browsers, Foxglove).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["to_jsonable", "dumps"]


def to_jsonable(obj):
    """A copy of ``obj`` that ``json.dumps(..., allow_nan=False)`` accepts."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, (str, int)):
        return obj
    return str(obj)


def dumps(obj, **kwargs) -> str:
    """``json.dumps`` of :func:`to_jsonable` (strict JSON)."""
    return json.dumps(to_jsonable(obj), allow_nan=False, **kwargs)
