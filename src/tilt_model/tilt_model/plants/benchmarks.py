"""The paper's two benchmark fields (section 3.2).

* eq. (22), the test function ``z = x * exp(-x^2 - (y - 20)^2)``.
  ASSUMPTION (the paper gives no domain): x in [-2, 2], y in [18, 22], which holds both
  'spikes' (at x = -+1/sqrt(2), y = 20) and the flat skirt of the function's Figure 3.
* eq. (23), the Van der Pol field, exactly as printed:
  ``x1' = x2``, ``x2' = -x1 - 0.02 (1 - x1^2) x2``.
  With the printed sign the origin is a weakly *stable* focus and the motion grows once
  |x1| > 1 -- the "unstable nonlinear system" of section 3.2.3.
  ASSUMPTION (the paper gives no domain): x1, x2 in [-3, 3]; the time response starts
  inside that square (see ``tilt_optimizer.cases``).
"""
from __future__ import annotations

import numpy as np

from ..plant import Plant, Variable


class PeaksPlant(Plant):
    """Paper eq. (22): z = x exp(-x^2 - (y - 20)^2) on x in [-2, 2], y in [18, 22]."""

    name = "peaks"
    description = "z = x*exp(-x^2-(y-20)^2), paper eq. (22)"
    inputs = (
        Variable("x", "-", -2.0, 2.0, "first input of eq. (22)"),
        Variable("y", "-", 18.0, 22.0, "second input of eq. (22)"),
    )
    outputs = (Variable("z", "-", description="eq. (22)"),)

    def _evaluate(self, X):
        x, y = X[:, 0], X[:, 1]
        return (x * np.exp(-x**2 - (y - 20.0) ** 2))[:, None]


class VanDerPolPlant(Plant):
    """Paper eq. (23): x1' = x2, x2' = -x1 - 0.02 (1 - x1^2) x2 on [-3, 3]^2."""

    name = "vanderpol"
    description = "Van der Pol field as printed in the paper, eq. (23)"
    #: the coefficient of eq. (23), with its printed sign
    mu = -0.02
    inputs = (
        Variable("x1", "-", -3.0, 3.0, "position state"),
        Variable("x2", "-", -3.0, 3.0, "velocity state"),
    )
    outputs = (
        Variable("x1_dot", "1/s", description="eq. (23), first row"),
        Variable("x2_dot", "1/s", description="eq. (23), second row"),
    )

    def _evaluate(self, X):
        x1, x2 = X[:, 0], X[:, 1]
        return np.stack([x2, -x1 + self.mu * (1.0 - x1**2) * x2], axis=1)
