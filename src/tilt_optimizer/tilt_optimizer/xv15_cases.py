"""The paper's tiltrotor cases (section 4): slices of the XV-15 model's q-dot field.

How every input that is not swept is held is part of each case's definition, the same for
every method compared (written here and in docs/cases.md):

* A reference trim is computed once per case with ``tilt_model.xv15.trim`` (level flight):
  nacelle 30 deg at 60 m/s (the middle of the paper's 37.9-79.6 m/s corridor) for the
  early-conversion cases, nacelle 70 deg at 77 m/s (the middle of 64-90 m/s) for the late
  ones.
* Held at that trim: pitch attitude theta, the angle of attack (so an airspeed V gives
  u = V cos(alpha_trim), w = V sin(alpha_trim)), collective and every control that is
  not swept. Held at zero: p, q, r, phi, psi, v and the lateral/differential controls
  (which are zero at a symmetric trim anyway).
* Airspeed is swept as the magnitude of (u, w) at the trim angle of attack; the field is
  the model's dynamics (non-zero q-dot away from the trim), as the paper says: "obtained
  from the dynamics models rather than trimmed static models".
* N = 9 for every 2-D case (the paper's nine samples for the early case; the paper does
  not give N for the others). Validation grids: about 1 m/s by 1 deg for airspeed and
  cyclic (the paper's Figure 18); 1 deg for the elevator.
* Elevator range -25..25 deg in every elevator case (the paper's early-stage range; it
  exceeds the aircraft's +-20 deg stop, as the paper's does).

The short-period case (section 4.3, eq. 24) holds u = 59 m/s, and theta and collective at
the trim for 59 m/s at nacelle 30 deg, the elevator (the redundant longitudinal control) and
every lateral state and control at zero, and sweeps w, q and delta_lon; outputs w-dot and
q-dot; N = 17, 16 neurons.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from tilt_model.plant import Plant, PlantError, Variable
from tilt_model.xv15 import XV15Plant, trim

from .cases import Case, register_case

__all__ = ["Xv15Slice", "reference_trim"]


@functools.lru_cache(maxsize=None)
def reference_trim(airspeed_mps: float, nacelle_deg: float):
    res = trim(airspeed_mps, nacelle_deg)
    if not res.converged:
        raise PlantError(f"no trim at {airspeed_mps} m/s, nacelle {nacelle_deg} deg: {res.message}")
    return res


class Xv15Slice(Plant):
    """XV-15 outputs over a few swept inputs, everything else held at a reference trim.

    ``sweep`` maps each swept input to its (lower, upper): an XV-15 input name, or
    ``"airspeed"`` (m/s, along the trim angle of attack). ``hold`` overrides held values.
    """

    def __init__(self, name: str, sweep: dict, outputs, *, trim_airspeed_mps: float, nacelle_deg: float,
                 hold: dict | None = None):
        self.base = XV15Plant()
        self.name = name
        ref = reference_trim(float(trim_airspeed_mps), float(nacelle_deg))
        self.template = np.asarray(ref.inputs, dtype=float).copy()
        names = self.base.input_names
        for key, value in (hold or {}).items():
            self.template[names.index(key)] = value
        u0, w0 = self.template[names.index("u")], self.template[names.index("w")]
        self.alpha_trim_rad = math.atan2(w0, u0)
        self.trim_airspeed_mps = float(trim_airspeed_mps)
        self.nacelle_deg = float(nacelle_deg)
        ins = []
        self._map = []
        for key, (lo, hi) in sweep.items():
            if key == "airspeed":
                ins.append(Variable("airspeed", "m/s", lo, hi, "airspeed along the trim angle of attack"))
                self._map.append(None)
            else:
                v = self.base.inputs[names.index(key)]
                ins.append(Variable(v.name, v.unit, lo, hi, v.description))
                self._map.append(names.index(key))
        self.inputs = tuple(ins)
        self._out = self.base.output_index(outputs)
        self.outputs = tuple(self.base.outputs[i] for i in self._out)
        self.description = (f"XV-15 {', '.join(o.name for o in self.outputs)} over "
                            f"{', '.join(v.name for v in self.inputs)}, nacelle {nacelle_deg:g} deg, "
                            f"rest at the {trim_airspeed_mps:g} m/s trim")

    def full_inputs(self, x: np.ndarray) -> np.ndarray:
        full = np.broadcast_to(self.template, (x.shape[0], self.template.size)).copy()
        names = self.base.input_names
        for j, idx in enumerate(self._map):
            if idx is None:
                full[:, names.index("u")] = x[:, j] * math.cos(self.alpha_trim_rad)
                full[:, names.index("w")] = x[:, j] * math.sin(self.alpha_trim_rad)
            else:
                full[:, idx] = x[:, j]
        return full

    def _evaluate(self, x):
        res = self.base.evaluate_batch(self.full_inputs(x))
        return res.outputs[:, self._out], res.ok

    def describe(self) -> dict:
        d = super().describe()
        d["held_at"] = dict(zip(self.base.input_names, self.template.tolist()))
        d["trim_airspeed_mps"] = self.trim_airspeed_mps
        d["nacelle_deg"] = self.nacelle_deg
        d["alpha_trim_rad"] = self.alpha_trim_rad
        return d


def _case(name, description, sweep, grid, *, v_ref, nacelle, n=9, outputs=("q_dot",), paper=None, hold=None,
          max_neurons=None, extra=(), output_weights=None):
    register_case(Case(
        name=name,
        description=description,
        make_plant=lambda: Xv15Slice(name, sweep, list(outputs), trim_airspeed_mps=v_ref, nacelle_deg=nacelle,
                                     hold=hold),
        n_samples=n,
        grid_shape=grid,
        max_neurons=max_neurons,
        assumptions=(f"held at the level-flight trim at {v_ref} m/s, nacelle {nacelle} deg (theta, alpha, "
                     f"collective and unswept controls); p, q, r, phi, psi, v and lateral controls zero",
                     *extra),
        paper=paper or {},
        output_weights=output_weights,
    ))


_case("xv15-early", "q-dot over airspeed 37.9-79.6 m/s and delta_lon -15..15 deg, nacelle 30 deg (Figure 18)",
      {"airspeed": (37.9, 79.6), "delta_lon": (-15.0, 15.0)}, (43, 31), v_ref=60.0, nacelle=30.0,
      paper={"random_mse": 0.018, "optimized_mse": 9.9e-4, "ratio": 18.2},
      extra=("validation grid 43 x 31: 0.993 m/s by 1 deg (the paper's 1 m/s by 1 deg, ends included)",))
_case("xv15-early-elevator", "q-dot over delta_ele -25..25 deg and delta_lon -15..15 deg, nacelle 30 deg (Figure 23)",
      {"delta_ele": (-25.0, 25.0), "delta_lon": (-15.0, 15.0)}, (51, 31), v_ref=60.0, nacelle=30.0,
      extra=("validation grid 1 deg by 1 deg", "N = 9 (not given by the paper)"))
_case("xv15-late", "q-dot over airspeed 64-90 m/s and delta_ele -25..25 deg, nacelle 70 deg (Figure 24)",
      {"airspeed": (64.0, 90.0), "delta_ele": (-25.0, 25.0)}, (27, 51), v_ref=77.0, nacelle=70.0,
      paper={"optimized_mse": 8.7e-4},
      extra=("validation grid 1 m/s by 1 deg", "N = 9 (not given by the paper)"))
_case("xv15-late-cyclic", "q-dot over delta_ele -25..25 deg and delta_lon -15..15 deg, nacelle 70 deg (Figure 25)",
      {"delta_ele": (-25.0, 25.0), "delta_lon": (-15.0, 15.0)}, (51, 31), v_ref=77.0, nacelle=70.0,
      extra=("validation grid 1 deg by 1 deg", "N = 9 (not given by the paper)"))
_case("xv15-short-period", "(w-dot, q-dot) over w -10..17 m/s, q -3..3 rad/s, delta_lon -15..15 deg, "
      "nacelle 30 deg, u = 59 m/s (section 4.3, eq. 24)",
      {"w": (-10.0, 17.0), "q": (-3.0, 3.0), "delta_lon": (-15.0, 15.0)}, (10, 13, 16), v_ref=59.0, nacelle=30.0,
      n=17, max_neurons=16, outputs=("w_dot", "q_dot"), hold={"u": 59.0, "delta_ele": 0.0}, output_weights="variance",
      extra=("u = 59 m/s; theta and collective from the 59 m/s trim; elevator (redundant control) at zero",
             "validation grid 10 x 13 x 16 (3 m/s, 0.5 rad/s, 2 deg)",
             "MSE summed over w_dot and q_dot, each divided by its variance on the grid (DEVIATION: the "
             "paper sums plain MSEs, but w_dot in m/s^2 is about 100 times q_dot in rad/s^2 here, so a "
             "plain sum would ignore q_dot)"))
