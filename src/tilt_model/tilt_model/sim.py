"""Fixed-step simulation of the full XV-15 (6-DoF, nacelle commanded), ROS-free.

The model is ``tilt_model.xv15`` (x-dot = F(x, u), eq. 14) with its public core
``evaluate_full``; this module adds what a flight simulation needs around it:

* **state** (per aircraft, a row of 13): the model's nine states
  ``[p, q, r, phi, theta, psi, u, v, w]``, the position ``[x_north, y_east, h]`` (m, height
  up) and the nacelle angle ``delta_IS`` (deg);
* **inputs**: the eight control-surface / rotor-control positions of the model
  (``delta_col .. delta_rud``, deg; clipped to the model's ranges, the clipping reported as
  saturation) and a nacelle-angle *command* (deg); the nacelle follows it at no more than
  ``nacelle_rate_dps`` (a rate-limited actuator; the surfaces are ideal: position = command,
  held over the step (zero-order hold, as a sampled controller's output));
* **integration**: classical RK4 at the fixed step ``dt_s``, with one of two treatments of
  the rotor and airframe loads:

  - ``integrator="rk4"``: every RK4 stage evaluates the whole model (4 model calls a step);
  - ``integrator="rk4-loads-held"`` (default): the model is evaluated once per step, at the
    step's start; its body-axis force and moment (rotors + airframe) are held over the step
    and RK4 integrates the rigid-body equations (eq. 13: gravity, inertial coupling,
    kinematics, position) with them. One model call a step (the model call costs ~1.6 ms of
    Python overhead on this machine, so 4 per 5 ms step cannot run in real time at 200 Hz);
    its rotor inflow starts from the last step's solution (``evaluate_full(inflow_guess=)``:
    the same solution to the solver's tolerance, one blade-element pass fewer: 2.2 -> 1.6 ms;
    a step whose warm start fails is solved again from the cold start).
    The loads are sampled like the controls; the error is first order in the step for the
    load terms only (tests/test_loop_sim.py bounds the difference to full RK4).

Every aircraft of a batch (rows) is independent, so several controllers can fly side by
side in one model call.

Assumptions written down here (and in docs/loop.md):
* [ASM] nacelle conversion rate limit 7.5 deg/s (``NACELLE_RATE_DPS``): not in the
  reference data; about 12 s for a full conversion, of the order flown on the XV-15;
* no wind, no turbulence, no sensor noise; airspeed = |(u, v, w)|;
* the nacelle's own motion does not feed back into the loads (the model takes the angle
  as an input; the inertia follows it, eom.inertia).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .xv15 import CONTROL_NAMES, STATE_NAMES, XV15Plant, evaluate_full
from .xv15 import eom as _eom

__all__ = ["XV15Sim", "SimStep", "SIM_STATE_NAMES", "SURFACE_NAMES", "NACELLE_RATE_DPS", "airspeed_mps",
           "INTEGRATORS"]

#: controls the simulator takes as positions (everything but the nacelle)
SURFACE_NAMES = tuple(CONTROL_NAMES[:8])
SIM_STATE_NAMES = tuple(STATE_NAMES) + ("x_north", "y_east", "h", "delta_IS")
NACELLE_RATE_DPS = 7.5  # [ASM] see the module docstring
INTEGRATORS = ("rk4", "rk4-loads-held")

_PLANT = XV15Plant()
_LIMITS = np.array([[v.lower, v.upper] for v in _PLANT.inputs[9:17]])  # (8, 2) deg
_NAC_LIMITS = (float(_PLANT.inputs[17].lower), float(_PLANT.inputs[17].upper))


def airspeed_mps(state) -> np.ndarray:
    """|(u, v, w)| per row (no wind)."""
    s = np.atleast_2d(state)
    return np.sqrt(s[:, 6] ** 2 + s[:, 7] ** 2 + s[:, 8] ** 2)


def _position_rate(states):
    """[x_north_dot, y_east_dot, h_dot] from body velocities and Euler angles."""
    phi, theta, psi, u, v, w = states[:, 3], states[:, 4], states[:, 5], states[:, 6], states[:, 7], states[:, 8]
    sf, cf, st, ct, sp, cp = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta), np.sin(psi), np.cos(psi)
    xn = u * ct * cp + v * (sf * st * cp - cf * sp) + w * (cf * st * cp + sf * sp)
    ye = u * ct * sp + v * (sf * st * sp + cf * cp) + w * (cf * st * sp - sf * cp)
    hd = u * st - v * sf * ct - w * cf * ct
    return np.stack([xn, ye, hd], axis=1)


@dataclass
class SimStep:
    """What one step reports."""

    state: np.ndarray  # (B, 13) after the step
    accel: np.ndarray  # (B, 9) the model's x-dot at the step's start (with the applied inputs)
    surfaces: np.ndarray  # (B, 8) applied positions (deg), after clipping
    saturated: np.ndarray  # (B, 8) bool: a command was clipped
    model_ok: np.ndarray  # (B,) bool: the model's rotor solution converged at the step start


class XV15Sim:
    """Fixed-step XV-15 simulator of ``n`` aircraft side by side (rows).

    >>> sim = XV15Sim(dt_s=0.005)
    >>> sim.reset_trim(trim(40.0, 30.0))            # level flight, one aircraft
    >>> out = sim.step(surfaces_deg, nacelle_cmd_deg)
    """

    def __init__(self, dt_s: float = 0.005, *, integrator: str = "rk4-loads-held",
                 nacelle_rate_dps: float = NACELLE_RATE_DPS):
        dt_s = float(dt_s)
        if not (math.isfinite(dt_s) and 1e-4 <= dt_s <= 0.1):
            raise ValueError(f"dt_s must be between 1e-4 and 0.1 s, got {dt_s}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {integrator!r}; use one of {list(INTEGRATORS)}")
        if not (math.isfinite(nacelle_rate_dps) and nacelle_rate_dps > 0):
            raise ValueError(f"nacelle_rate_dps must be positive, got {nacelle_rate_dps}")
        self.dt_s = dt_s
        self.integrator = integrator
        self.nacelle_rate_dps = float(nacelle_rate_dps)
        self.state = np.zeros((0, len(SIM_STATE_NAMES)))
        self.t_s = 0.0
        self.steps = 0
        self.model_calls = 0
        self._inflow = None

    # ------------------------------------------------------------------ set-up
    def reset(self, state) -> np.ndarray:
        """Start from ``state`` (B, 13) or (13,) in SIM_STATE_NAMES order."""
        S = np.array(state, dtype=float, ndmin=2)
        if S.ndim != 2 or S.shape[1] != len(SIM_STATE_NAMES):
            raise ValueError(f"state must be (B, {len(SIM_STATE_NAMES)}) {list(SIM_STATE_NAMES)}, got {np.shape(state)}")
        if not np.all(np.isfinite(S)):
            raise ValueError("state must be finite")
        if np.any((S[:, 12] < _NAC_LIMITS[0]) | (S[:, 12] > _NAC_LIMITS[1])):
            raise ValueError(f"nacelle angle outside {_NAC_LIMITS} deg")
        self.state = S.copy()
        self.t_s = 0.0
        self.steps = 0
        self._inflow = None  # the last model call's rotor inflow: the next call's start
        return self.state

    @staticmethod
    def state_from_trim(trim_result, *, height_m: float = 0.0, n: int = 1) -> np.ndarray:
        """(n, 13) sim states at a level-flight trim (``tilt_model.xv15.trim``)."""
        x = np.asarray(trim_result.inputs, dtype=float)
        row = np.concatenate([x[:9], [0.0, 0.0, float(height_m)], [x[17]]])
        return np.tile(row, (n, 1))

    def reset_trim(self, trim_result, *, height_m: float = 0.0, n: int = 1) -> np.ndarray:
        return self.reset(self.state_from_trim(trim_result, height_m=height_m, n=n))

    # ------------------------------------------------------------------ stepping
    def _model_inputs(self, states9, surfaces, nac):
        X = np.empty((states9.shape[0], 18))
        X[:, :9] = states9
        X[:, 9:17] = surfaces
        X[:, 17] = nac
        return X

    def _full_deriv(self, S, surfaces, nac):
        xdot, ok, _ = evaluate_full(self._model_inputs(S[:, :9], surfaces, nac))
        self.model_calls += 1
        return np.concatenate([xdot, _position_rate(S)], axis=1), xdot, ok

    def step(self, surfaces_deg, nacelle_cmd_deg) -> SimStep:
        """Advance every aircraft by one step with the given commands held over it.

        ``surfaces_deg`` (B, 8) in SURFACE_NAMES order; ``nacelle_cmd_deg`` (B,) or scalar."""
        S = self.state
        B = S.shape[0]
        if B == 0:
            raise RuntimeError("reset the simulator first")
        U = np.array(surfaces_deg, dtype=float, ndmin=2)
        if U.shape != (B, 8):
            raise ValueError(f"surfaces_deg must be ({B}, 8) {list(SURFACE_NAMES)}, got {np.shape(surfaces_deg)}")
        ncmd = np.broadcast_to(np.asarray(nacelle_cmd_deg, dtype=float), (B,))
        if not (np.all(np.isfinite(U)) and np.all(np.isfinite(ncmd))):
            raise ValueError("commands must be finite")
        Uc = np.clip(U, _LIMITS[:, 0], _LIMITS[:, 1])
        sat = Uc != U
        nac = S[:, 12].copy()
        dt = self.dt_s
        x9 = S[:, :12]
        if self.integrator == "rk4":
            k1, xdot, ok = self._full_deriv(S, Uc, nac)
            k2 = self._full_deriv(np.column_stack([x9 + 0.5 * dt * k1, nac]), Uc, nac)[0]
            k3 = self._full_deriv(np.column_stack([x9 + 0.5 * dt * k2, nac]), Uc, nac)[0]
            k4 = self._full_deriv(np.column_stack([x9 + dt * k3, nac]), Uc, nac)[0]
        else:
            # the rotor inflow starts from the last step's (warm start: the same solution to
            # the solver's tolerance, one blade-element pass fewer a step)
            X = self._model_inputs(S[:, :9], Uc, nac)
            guess = self._inflow if self._inflow is not None and self._inflow.shape[0] == 2 * B else None
            xdot, ok, det = evaluate_full(X, inflow_guess=guess)
            if guess is not None and not ok.all():  # never worse than the cold start
                xdot, ok, det = evaluate_full(X)
            self._inflow = det["rotor"]["lambda"].copy()
            self.model_calls += 1
            F, Mo = det["force_N"], det["moment_Nm"]
            nac_rad = np.radians(nac)

            def deriv(X):
                return np.concatenate([_eom.state_derivative(X[:, :9], F, Mo, nac_rad), _position_rate(X)], axis=1)

            k1 = np.concatenate([xdot, _position_rate(x9)], axis=1)
            k2 = deriv(x9 + 0.5 * dt * k1)
            k3 = deriv(x9 + 0.5 * dt * k2)
            k4 = deriv(x9 + dt * k3)
        new = x9 + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        # nacelle: rate-limited towards its command, inside its range
        target = np.clip(ncmd, *_NAC_LIMITS)
        nac_new = nac + np.clip(target - nac, -self.nacelle_rate_dps * dt, self.nacelle_rate_dps * dt)
        new[:, 5] = (new[:, 5] + math.pi) % (2.0 * math.pi) - math.pi  # heading in [-pi, pi)
        self.state = np.column_stack([new, nac_new])
        self.t_s = (self.steps + 1) * dt
        self.steps += 1
        return SimStep(state=self.state.copy(), accel=xdot, surfaces=Uc, saturated=sat, model_ok=ok)
