"""Multi-axis dynamic inversion of the XV-15 with a surrogate network as the inverse. ROS-free.

Design (written down here and in docs/loop.md; the choices are this module's, not the paper's):

**Effectors.** The controller moves three pilot-like inputs ``s_lat, s_lon, s_ped`` (each
-1..1, a fraction of full throw) and the collective (deg). A nacelle-scheduled mixer maps
them to the model's eight controls, as the XV-15's stick and pedals drive the rotor
controls and the fixed-wing surfaces together, the rotor controls washed out towards
airplane mode (``w_h = cos(nacelle)``):

    delta_dcol = 5 s_lat w_h     delta_ail = 20 s_lat    (roll)
    delta_lon  = 15 s_lon        delta_ele = 25 s_lon    (pitch; the trim's elevator gearing)
    delta_dlon = 10 s_ped w_h    delta_rud = 20 s_ped    (yaw)
    delta_lat  = 0               delta_col = collective

(the throws are the model's ranges, tilt_model.xv15.params; a level trim of the model has
dcol = lat = dlon = ail = rud = 0 and ele = 25/15 lon, so every trim is a mixer setting).

**Inner loop: incremental NDI of the angular accelerations (p', q', r').** With the rate
command ``w_c`` and the measured rates ``w`` the wanted acceleration is
``nu = K_w (w_c - w)``; the acceleration now is estimated by differencing the rates over
the last step, ``w'_est = (w_k - w_(k-1)) / dt`` (the response to the previous inputs
``s_(k-1)``). The inverse finds the new inputs ``s`` with

    f(x, s) = f(x, s_(k-1)) + (nu - w'_est)

where ``f`` is (a) a surrogate network over (airspeed, nacelle, s_lat, s_lon, s_ped), solved
with ``tilt_surrogate.inverse.solve_inverse`` (Newton on its analytic Jacobian, from
``s_(k-1)``; ``f(x, s_(k-1))`` is taken at the last answer, see NetworkInverse); (b) the true
model at the full current state (one Newton step on a central
finite-difference Jacobian, one batched model call of 7 points); (c) a network trained on a
random sample pattern. The part of ``f`` the network does not know (damping, coupling,
collective) is in the measured ``w'_est``; the network supplies the control effectiveness
and its nonlinearity.

**Outer loops** (the same for every inverse): attitude -> rate commands
(``p_c = K_phi (0 - phi)``, ``q_c = K_theta (theta_c - theta)``, ``r_c`` = heading hold in
helicopter mode blended into sideslip damping ``K_beta v / V`` in airplane mode, plus turn
coordination), each plus the scenario's doublets and limited to 0.35 rad/s; airspeed and
height through collective and pitch attitude, blended with ``w_h^2`` / ``w_a^2 = sin^2``:
helicopter mode holds height with collective and airspeed with pitch attitude, airplane
mode airspeed with collective (power) and height with pitch attitude, each around the
level-flight trim of the schedule (feed-forward of collective and pitch attitude from
``tilt_model.xv15.trim`` at the scenario's waypoints, linear in time between them), PI on
the collective.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .inverse import solve_inverse
from .rbf import RBFNetwork

__all__ = ["PILOT_NAMES", "NETWORK_INPUTS", "NETWORK_OUTPUTS", "mix", "unmix_trim", "Gains", "NDIController",
           "NetworkInverse", "TrueInverse", "Guidance", "corridor_trims", "train_loop_network", "check_loop_network", "ControlOutput"]

PILOT_NAMES = ("s_lat", "s_lon", "s_ped")
NETWORK_INPUTS = ("airspeed", "delta_IS") + PILOT_NAMES
NETWORK_OUTPUTS = ("p_dot", "q_dot", "r_dot")
# full throws of the mixer (deg), the model's control ranges (tilt_model.xv15.params)
THROW_DCOL, THROW_AIL, THROW_LON, THROW_ELE, THROW_DLON, THROW_RUD = 5.0, 20.0, 15.0, 25.0, 10.0, 20.0


def mix(pilot, collective_deg, nacelle_deg) -> np.ndarray:
    """(B, 3) pilot inputs, (B,) collective and nacelle -> (B, 8) model controls
    ``[col, dcol, lat, lon, dlon, ail, ele, rud]`` (deg)."""
    P = np.atleast_2d(np.asarray(pilot, dtype=float))
    B = P.shape[0]
    wh = np.cos(np.radians(np.broadcast_to(np.asarray(nacelle_deg, dtype=float), (B,))))
    out = np.zeros((B, 8))
    out[:, 0] = collective_deg
    out[:, 1] = THROW_DCOL * P[:, 0] * wh
    out[:, 3] = THROW_LON * P[:, 1]
    out[:, 4] = THROW_DLON * P[:, 2] * wh
    out[:, 5] = THROW_AIL * P[:, 0]
    out[:, 6] = THROW_ELE * P[:, 1]
    out[:, 7] = THROW_RUD * P[:, 2]
    return out


def unmix_trim(trim_inputs) -> tuple[np.ndarray, float]:
    """Pilot inputs and collective of a level trim (18 model inputs)."""
    x = np.asarray(trim_inputs, dtype=float)
    return np.array([0.0, x[12] / THROW_LON, 0.0]), float(x[9])


# ----------------------------------------------------------------------------- trims
def corridor_trims(points, *, height_m: float = 0.0):
    """Level-flight trims at ``points`` [(airspeed_mps, nacelle_deg), ...] (continuation
    along the list); a point that does not trim is a ValueError naming it."""
    from tilt_model.xv15 import trim

    out = []
    guess = None
    for V, nac in points:
        r = trim(float(V), float(nac), guess=guess)
        if not r.converged:
            r = trim(float(V), float(nac))
        if not r.converged:
            raise ValueError(f"no level-flight trim of the model at {V:g} m/s, nacelle {nac:g} deg: {r.message}")
        x = r.inputs
        guess = [x[9], x[12], math.degrees(x[4]), x[10], x[11], x[13]]
        out.append(r)
    return out


class Guidance:
    """Scenario -> commands at time t: airspeed, nacelle, height, the trim feed-forward
    (collective, pitch attitude, pilot s_lon), linear in time between the waypoints' trims."""

    def __init__(self, scenario, trims=None):
        self.scenario = scenario
        W = scenario.waypoints
        if trims is None:
            trims = corridor_trims([(v, n) for _, v, n in W])
        if len(trims) != len(W):
            raise ValueError("one trim per waypoint")
        self.trims = trims
        self.t = W[:, 0]
        self.col_ff = np.array([r.inputs[9] for r in trims])
        self.theta_ff = np.array([r.inputs[4] for r in trims])
        self.slon_ff = np.array([r.inputs[12] / THROW_LON for r in trims])

    def __call__(self, t: float) -> dict:
        sc = self.scenario
        return {"airspeed_mps": float(sc.airspeed_cmd(t)), "nacelle_deg": float(sc.nacelle_cmd(t)),
                "height_m": sc.height_m, "collective_ff_deg": float(np.interp(t, self.t, self.col_ff)),
                "theta_ff_rad": float(np.interp(t, self.t, self.theta_ff)),
                "s_lon_ff": float(np.interp(t, self.t, self.slon_ff)), "rate_extra": sc.rate_extra(t)}

    def initial_state(self):
        """Sim state (13,) at the first waypoint's trim, at the scenario's height."""
        x = np.asarray(self.trims[0].inputs, dtype=float)
        return np.concatenate([x[:9], [0.0, 0.0, self.scenario.height_m, x[17]]])

    def initial_controls(self):
        return unmix_trim(self.trims[0].inputs)


# ----------------------------------------------------------------------------- networks
def _held_inputs(samples, trims, nearest):
    """Model inputs (n, 18) for network samples (airspeed, nacelle, pilot) with the other
    states and the collective held at trim ``nearest[i]`` (alpha, theta, collective)."""
    n = samples.shape[0]
    X = np.zeros((n, 18))
    th = np.array([r.inputs[4] for r in trims])[nearest]
    alpha = np.array([math.atan2(r.inputs[8], r.inputs[6]) for r in trims])[nearest]
    col = np.array([r.inputs[9] for r in trims])[nearest]
    V = samples[:, 0]
    X[:, 4] = th
    X[:, 6] = V * np.cos(alpha)
    X[:, 8] = V * np.sin(alpha)
    X[:, 9:17] = mix(samples[:, 2:5], col, samples[:, 1])
    X[:, 17] = samples[:, 1]
    return X


def train_loop_network(trims, *, n_samples: int = 600, pattern: str = "corridor", seed: int = 0,
                       max_neurons: int | None = 200, spread: float | None = 0.7,
                       airspeed_pad_mps: float = 8.0) -> RBFNetwork:
    """An RBF network of (p', q', r') over (airspeed, nacelle, s_lat, s_lon, s_ped), trained
    on the true model (tilt_model.xv15.evaluate_full) with rates zero and the other states
    held at the nearest corridor trim.

    ``pattern="corridor"``: Latin-hypercube samples (scipy.stats.qmc, ``seed``) around each
    trim of ``trims``: airspeed +-``airspeed_pad_mps``, nacelle +-4 deg, pilot inputs over
    their whole range. ``pattern="random"``: the same number of samples
    uniform over the whole domain (the random-pattern reference). Samples where the
    model's rotor solution fails are dropped. Spread 0.7 (wider than the suite's
    ``default_spread`` rule, 0.28 here): the field is close to linear in the pilot inputs,
    and the wide basis gives its slopes (the control effectiveness the inversion needs)
    to 6-16 % RMS on the diagonal against 23-46 % with the narrow one (measured on 170
    points along the corridor, docs/loop.md).
    """
    from scipy.stats import qmc

    from tilt_model.xv15 import evaluate_full

    if pattern not in ("corridor", "random"):
        raise ValueError(f"unknown pattern {pattern!r}; use 'corridor' or 'random'")
    if n_samples < 10:
        raise ValueError("n_samples must be at least 10")
    Vt = np.array([math.hypot(r.inputs[6], r.inputs[8]) for r in trims])
    Nt = np.array([r.inputs[17] for r in trims])
    v_lo, v_hi = max(0.0, Vt.min() - airspeed_pad_mps), min(140.0, Vt.max() + airspeed_pad_mps)
    lo = np.array([v_lo, 0.0, -1.0, -1.0, -1.0])
    hi = np.array([v_hi, 90.0, 1.0, 1.0, 1.0])
    rng = np.random.default_rng(seed)
    if pattern == "corridor":
        per = int(math.ceil(n_samples / len(trims)))
        rows = []
        for j, r in enumerate(trims):
            u = qmc.LatinHypercube(d=5, seed=rng).random(per) * 2.0 - 1.0
            rows.append(np.column_stack([Vt[j] + airspeed_pad_mps * u[:, 0], Nt[j] + 4.0 * u[:, 1], u[:, 2:]]))
        S = np.clip(np.vstack(rows)[:n_samples], lo, hi)
    else:
        S = lo + rng.random((n_samples, 5)) * (hi - lo)
    d = ((S[:, [0]] - Vt[None]) / 100.0) ** 2 + ((S[:, [1]] - Nt[None]) / 90.0) ** 2
    nearest = np.argmin(d, axis=1)
    xdot, ok, _ = evaluate_full(_held_inputs(S, trims, nearest))
    ok &= np.all(np.isfinite(xdot[:, :3]), axis=1)
    S, Y = S[ok], xdot[ok, :3]
    net = RBFNetwork(spread=spread, max_neurons=min(max_neurons or len(S) - 1, len(S) - 1))
    return net.fit(S, Y, bounds=np.column_stack([lo, hi]), input_names=list(NETWORK_INPUTS),
                   output_names=list(NETWORK_OUTPUTS), input_units=["m/s", "deg", "-", "-", "-"],
                   output_units=["rad/s^2"] * 3)


# ----------------------------------------------------------------------------- inverses

def check_loop_network(network: RBFNetwork, source: str = "the loop network") -> None:
    """The loop's network must map NETWORK_INPUTS -> NETWORK_OUTPUTS (by name, in order)."""
    if (list(network.input_names) != list(NETWORK_INPUTS)
            or list(network.output_names) != list(NETWORK_OUTPUTS)):
        raise ValueError(f"{source} must map {list(NETWORK_INPUTS)} -> {list(NETWORK_OUTPUTS)}, "
                         f"got {network.input_names} -> {network.output_names}")


class NetworkInverse:
    """The inverse on a network of (p', q', r') over NETWORK_INPUTS.

    Each step is one ``solve_inverse`` call (from the previous inputs): the wanted output
    is the network's output at the last answer plus the increment, ``f(x_(k-1), s_(k-1)) +
    (nu - w'_est)``, where ``f(x_(k-1), s_(k-1)) = wanted + residual`` of the last call, so
    no second network call is needed (the first step asks the network once). The small
    change of (airspeed, nacelle) over one step is left to the measured acceleration, as
    everything else the increment does not model.

    ``solver``: None (in-process ``tilt_surrogate.inverse.solve_inverse`` on ``network``) or
    a callable ``solver(sched (2,), wanted (3,), x0 (3,)) -> (controls (3,), converged,
    residual (3,))`` (the ROS controller passes one that calls the surrogate node's
    ``solve_inverse`` service); ``predictor(row (5,)) -> (3,)`` likewise for the first step.
    """

    kind = "network"

    def __init__(self, network: RBFNetwork | None = None, label: str = "network", *, solver=None, predictor=None,
                 bounds=None):
        if network is not None:
            check_loop_network(network)
            bounds = network.bounds
        elif solver is None or predictor is None or bounds is None:
            raise ValueError("give a network, or a solver, a predictor and the network's bounds")
        self.net = network
        self.label = label
        b = np.asarray(bounds, dtype=float)
        self._sched_lo, self._sched_hi = b[:2, 0], b[:2, 1]
        self.solver = solver or self._solve_local
        self.predictor = predictor or (lambda row: self.net.predict(row[None])[0])
        self.base = None  # network output at the last answer

    def _solve_local(self, sched, wanted, x0):
        res = solve_inverse(self.net, sched[None], wanted[None], state_names=NETWORK_INPUTS[:2],
                            wanted_names=NETWORK_OUTPUTS, free_inputs=PILOT_NAMES, x0=x0[None])
        return res.controls[0], bool(res.converged[0]), res.residual[0]

    def schedule(self, state13) -> np.ndarray:
        V = math.sqrt(state13[6] ** 2 + state13[7] ** 2 + state13[8] ** 2)
        return np.clip([V, state13[12]], self._sched_lo, self._sched_hi)

    def reset(self):
        self.base = None

    def request(self, state13, pilot_prev, delta):
        """(sched (2,), wanted (3,), x0 (3,)) of this step's solve (needs ``base``)."""
        return self.schedule(state13), self.base + delta, np.asarray(pilot_prev, dtype=float)

    def answer(self, wanted, u, conv, resid):
        self.base = np.asarray(wanted, dtype=float) + np.asarray(resid, dtype=float)
        return np.asarray(u, dtype=float), bool(conv)

    def increment(self, state13, pilot_prev, collective_deg, delta):
        if self.base is None:
            self.base = np.asarray(self.predictor(np.concatenate([self.schedule(state13), pilot_prev])), dtype=float)
        sched, wanted, x0 = self.request(state13, pilot_prev, delta)
        u, conv, resid = self.solver(sched, wanted, x0)
        return self.answer(wanted, u, conv, resid)


class TrueInverse:
    """The inverse on the true model at the full current state: one Newton step on a
    central finite-difference Jacobian of (p', q', r') in the pilot inputs (7 points, one
    batched model call)."""

    kind = "true"
    label = "true_inverse"

    def __init__(self, h: float = 1e-3):
        self.h = float(h)

    def reset(self):
        pass

    def increment(self, state13, pilot_prev, collective_deg, delta):
        from tilt_model.xv15 import evaluate_full

        P = np.vstack([pilot_prev, pilot_prev + np.diag([self.h] * 3), pilot_prev - np.diag([self.h] * 3)])
        X = np.zeros((7, 18))
        X[:, :9] = state13[:9]
        X[:, 9:17] = mix(P, collective_deg, state13[12])
        X[:, 17] = state13[12]
        xdot, ok, _ = evaluate_full(X)
        J = (xdot[1:4, :3] - xdot[4:7, :3]).T / (2.0 * self.h)  # (3 outputs, 3 inputs)
        try:
            step = np.linalg.solve(J, delta)
        except np.linalg.LinAlgError:
            step = np.linalg.pinv(J, rcond=1e-9) @ delta
        if not np.all(np.isfinite(step)) or not ok.all():
            return pilot_prev.copy(), False
        return np.clip(pilot_prev + step, -1.0, 1.0), True


# ----------------------------------------------------------------------------- controller
@dataclass
class Gains:
    k_rate: tuple = (6.0, 6.0, 3.0)  # 1/s: inner-loop bandwidth per axis
    k_phi: float = 2.0  # 1/s
    k_theta: float = 2.0  # 1/s
    k_psi: float = 0.5  # 1/s (heading hold, helicopter mode)
    k_beta: float = 1.5  # rad/s per rad of sideslip (airplane mode)
    rate_limit_radps: float = 0.35
    k_h: float = 0.3  # (m/s) climb command per m height error
    climb_limit_mps: float = 4.0
    k_hdot_col: float = 1.5  # deg collective per m/s climb-rate error (helicopter mode)
    ki_hdot_col: float = 0.5
    k_v_theta: float = 0.015  # rad pitch per m/s airspeed error (helicopter mode)
    k_v_col: float = 0.8  # deg collective per m/s airspeed error (airplane mode)
    ki_v_col: float = 0.15
    k_hdot_theta: float = 0.8  # rad pitch per rad flight-path error (airplane mode)
    theta_limit_rad: float = 0.35


@dataclass
class ControlOutput:
    surfaces: np.ndarray  # (8,) deg, SURFACE_NAMES order
    nacelle_cmd_deg: float
    rate_cmd: np.ndarray  # (3,) p, q, r commands (rad/s)
    pilot: np.ndarray  # (3,) s_lat, s_lon, s_ped
    collective_deg: float
    pilot_saturated: np.ndarray  # (3,) bool: on +-1
    inverse_converged: bool
    inverse_s: float  # wall time of the inverse call
    extra: dict = field(default_factory=dict)


class NDIController:
    """The whole controller; ``step(t, state13)`` once per control period ``dt_s``."""

    def __init__(self, inverse, guidance: Guidance, *, dt_s: float, gains: Gains | None = None,
                 delay_steps: int = 0):
        """``delay_steps``: the command computed from state k is applied from step
        k + delay_steps on (0: at once; 1: one step of computation time, so the simulator
        and the controller can work at the same time). The increment then starts from the
        inputs applied over the last step (the answer ``delay_steps`` steps back), which
        the measured acceleration belongs to."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError("dt_s must be positive")
        if int(delay_steps) not in (0, 1, 2):
            raise ValueError(f"delay_steps must be 0, 1 or 2, got {delay_steps}")
        self.inverse = inverse
        self.guidance = guidance
        self.dt_s = float(dt_s)
        self.delay_steps = int(delay_steps)
        self.g = gains or Gains()
        self.reset()

    def reset(self, state13=None, pilot=None, collective_deg=None):
        s0, c0 = self.guidance.initial_controls()
        self.pilot = np.array(s0 if pilot is None else pilot, dtype=float)
        self.collective = float(c0 if collective_deg is None else collective_deg)
        self.prev_rates = None if state13 is None else np.asarray(state13[:3], dtype=float).copy()
        self.i_h = 0.0
        self.i_v = 0.0
        self.psi_ref = 0.0 if state13 is None else float(state13[5])
        if hasattr(self.inverse, "reset"):
            self.inverse.reset()
        # the last delay_steps + 1 answers (pilot inputs, network output there), oldest first
        self.history = [(self.pilot.copy(), None)] * (self.delay_steps + 1)

    def applied_reference(self):
        """(pilot inputs applied over the last step, the network output there or None)."""
        return self.history[0]

    def set_applied(self, pilot, base=None):
        """The simulator applied ``pilot`` over the last step instead (a missed deadline);
        ``base``: the network output at those inputs if known (None: ask the network)."""
        self.history[0] = (np.clip(np.asarray(pilot, dtype=float), -1.0, 1.0), base)

    def begin(self, t: float, state13) -> dict:
        """Everything of a step before the inverse: outer loops, rate commands, the
        wanted increment ``delta``; :meth:`end` finishes the step with the inverse's answer
        (the ROS controller calls the surrogate service in between)."""
        x = np.asarray(state13, dtype=float)
        g = self.g
        cmd = self.guidance(t)
        p, q, r, phi, theta, psi, u, v, w = x[:9]
        h, nac = x[11], x[12]
        V = math.sqrt(u * u + v * v + w * w)
        st, ct, sf, cf = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
        hdot = u * st - v * sf * ct - w * cf * ct
        nac_r = math.radians(nac)
        wh, wa = math.cos(nac_r) ** 2, math.sin(nac_r) ** 2
        dV = cmd["airspeed_mps"] - V
        hdot_c = max(-g.climb_limit_mps, min(g.climb_limit_mps, g.k_h * (cmd["height_m"] - h)))
        dhd = hdot_c - hdot
        Vs = max(V, 15.0)
        # airspeed / height: collective (PI) and pitch attitude, blended by nacelle angle
        self.i_h += self.dt_s * dhd * wh
        self.i_v += self.dt_s * dV * wa
        col = (cmd["collective_ff_deg"] + wh * (g.k_hdot_col * dhd + g.ki_hdot_col * self.i_h)
               + wa * (g.k_v_col * dV + g.ki_v_col * self.i_v))
        col = max(-5.0, min(55.0, col))
        theta_c = cmd["theta_ff_rad"] - wh * g.k_v_theta * dV + wa * g.k_hdot_theta * dhd / Vs
        theta_c = max(-g.theta_limit_rad, min(g.theta_limit_rad, theta_c))
        # attitude -> rate commands, plus the scenario's doublets
        beta = math.asin(max(-1.0, min(1.0, v / Vs)))
        dpsi = (self.psi_ref - psi + math.pi) % (2 * math.pi) - math.pi
        rc = np.array([g.k_phi * (0.0 - phi), g.k_theta * (theta_c - theta),
                       wh * g.k_psi * dpsi + wa * g.k_beta * beta + 9.80665 * sf * ct / Vs])
        rc = np.clip(rc, -g.rate_limit_radps, g.rate_limit_radps) + cmd["rate_extra"]
        # incremental NDI on (p', q', r')
        rates = x[:3]
        wdot = np.zeros(3) if self.prev_rates is None else (rates - self.prev_rates) / self.dt_s
        nu = np.asarray(g.k_rate) * (rc - rates)
        self.prev_rates = rates.copy()
        ref, base = self.history[0]
        if hasattr(self.inverse, "base"):
            self.inverse.base = base
        return {"x": x, "col": col, "nac": nac, "rc": rc, "delta": nu - wdot, "cmd": cmd, "theta_c": theta_c,
                "pilot_ref": ref}

    def end(self, ctx: dict, pilot, conv: bool, inverse_s: float = 0.0) -> ControlOutput:
        self.pilot = np.clip(np.asarray(pilot, dtype=float), -1.0, 1.0)
        self.history = self.history[1:] + [(self.pilot.copy(), getattr(self.inverse, "base", None))]
        self.collective = ctx["col"]
        surf = mix(self.pilot[None], ctx["col"], ctx["nac"])[0]
        cmd = ctx["cmd"]
        return ControlOutput(surfaces=surf, nacelle_cmd_deg=cmd["nacelle_deg"], rate_cmd=ctx["rc"],
                             pilot=self.pilot.copy(), collective_deg=ctx["col"],
                             pilot_saturated=np.abs(self.pilot) >= 1.0 - 1e-9, inverse_converged=bool(conv),
                             inverse_s=inverse_s,
                             extra={"airspeed_cmd_mps": cmd["airspeed_mps"], "theta_cmd_rad": ctx["theta_c"],
                                    "height_cmd_m": cmd["height_m"]})

    def step(self, t: float, state13) -> ControlOutput:
        ctx = self.begin(t, state13)
        t0 = time.perf_counter()
        pilot, conv = self.inverse.increment(ctx["x"], ctx["pilot_ref"], ctx["col"], ctx["delta"])
        return self.end(ctx, pilot, conv, time.perf_counter() - t0)


# ----------------------------------------------------------------------------- loop
@dataclass
class LoopResult:
    label: str
    t_s: np.ndarray  # (n+1,)
    states: np.ndarray  # (n+1, 13)
    rate_cmd: np.ndarray  # (n, 3)
    surfaces: np.ndarray  # (n, 8) applied (after the simulator's clipping)
    pilot: np.ndarray  # (n, 3)
    collective_deg: np.ndarray  # (n,)
    nacelle_cmd_deg: np.ndarray  # (n,)
    airspeed_cmd_mps: np.ndarray  # (n,)
    saturated: np.ndarray  # (n, 8) bool: surface clipped by the simulator
    pilot_saturated: np.ndarray  # (n, 3) bool
    inverse_converged: np.ndarray  # (n,) bool
    inverse_s: np.ndarray  # (n,) wall time of each inverse call
    step_s: np.ndarray  # (n,) wall time of each whole step (controller + simulator)
    wall_s: float
    deadline_misses: int
    model_failures: int
    completed_steps: int

    def rms_tracking_error(self) -> dict:
        """RMS of (rate - rate command) per axis over the steps flown (rad/s)."""
        n = self.completed_steps
        e = self.states[:n, :3] - self.rate_cmd[:n]
        return {a: float(np.sqrt(np.mean(e[:, i] ** 2))) for i, a in enumerate(("p", "q", "r"))}


def run_loop(guidance: Guidance, inverse, *, sim=None, gains: Gains | None = None, realtime: bool = False,
             label: str | None = None, callback=None, delay_steps: int = 0) -> LoopResult:
    """Fly ``guidance.scenario`` with the NDI controller on ``inverse`` and the XV-15
    simulator (tilt_model.sim.XV15Sim, a new one at the scenario's rate unless given).

    ``delay_steps``: the command computed from state k is applied from step k + delay_steps
    (see NDIController). ``realtime``: each step starts at its wall-clock deadline (sleeping until then);
    otherwise as fast as possible. A deadline miss is a step whose controller + simulator
    time exceeds the control period (in real time: a step that ends after the next one
    should start). Stops early if the state becomes non-finite or leaves the model's
    envelope (airspeed above 140 m/s, |attitude| above 60 deg).
    """
    from tilt_model.sim import XV15Sim

    sc = guidance.scenario
    dt = sc.dt_s
    n = sc.n_steps
    sim = sim or XV15Sim(dt_s=dt)
    if abs(sim.dt_s - dt) > 1e-12:
        raise ValueError(f"simulator step {sim.dt_s} s differs from the scenario's {dt} s")
    x0 = guidance.initial_state()
    sim.reset(x0)
    ctl = NDIController(inverse, guidance, dt_s=dt, gains=gains, delay_steps=delay_steps)
    ctl.reset(x0)
    s0, c0 = guidance.initial_controls()
    pending = [(mix(s0[None], c0, x0[12])[0], float(x0[12]))] * int(delay_steps)  # applied before any answer
    S = np.full((n + 1, 13), np.nan)
    S[0] = x0
    R = np.zeros((n, 3))
    U = np.zeros((n, 8))
    Pl = np.zeros((n, 3))
    C = np.zeros(n)
    NC = np.zeros(n)
    VC = np.zeros(n)
    SAT = np.zeros((n, 8), dtype=bool)
    PSAT = np.zeros((n, 3), dtype=bool)
    CONV = np.zeros(n, dtype=bool)
    TINV = np.zeros(n)
    TSTEP = np.zeros(n)
    misses = 0
    fails = 0
    done = n
    pc = time.perf_counter
    start = pc()
    for k in range(n):
        if realtime:
            wait = start + k * dt - pc()
            if wait > 0:
                time.sleep(wait)
        t0 = pc()
        out = ctl.step(k * dt, S[k])
        pending.append((out.surfaces, out.nacelle_cmd_deg))
        surf, ncmd = pending.pop(0)
        st = sim.step(surf[None], ncmd)
        t1 = pc()
        TSTEP[k] = t1 - t0
        if realtime:
            misses += int(t1 > start + (k + 1) * dt)
        else:
            misses += int(t1 - t0 > dt)
        S[k + 1] = st.state[0]
        R[k], U[k], Pl[k], C[k] = out.rate_cmd, st.surfaces[0], out.pilot, out.collective_deg
        NC[k], VC[k] = out.nacelle_cmd_deg, out.extra["airspeed_cmd_mps"]
        SAT[k], PSAT[k], CONV[k], TINV[k] = st.saturated[0], out.pilot_saturated, out.inverse_converged, out.inverse_s
        fails += int(not st.model_ok[0])
        if callback is not None:
            callback(k, S[k + 1], out)
        x = S[k + 1]
        if (not np.all(np.isfinite(x)) or math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2) > 140.0
                or abs(x[3]) > math.pi / 3 or abs(x[4]) > math.pi / 3):
            done = k + 1
            break
    wall = pc() - start
    return LoopResult(label=label or getattr(inverse, "label", "loop"), t_s=np.arange(n + 1) * dt, states=S,
                      rate_cmd=R, surfaces=U, pilot=Pl, collective_deg=C, nacelle_cmd_deg=NC, airspeed_cmd_mps=VC,
                      saturated=SAT, pilot_saturated=PSAT, inverse_converged=CONV, inverse_s=TINV, step_s=TSTEP,
                      wall_s=wall, deadline_misses=misses, model_failures=fails, completed_steps=done)


def conversion_check(result: LoopResult, scenario) -> dict:
    """Did the flight convert end to end and back inside the corridor?"""
    n = result.completed_steps
    S = result.states[: n + 1]
    V = np.sqrt(S[:, 6] ** 2 + S[:, 7] ** 2 + S[:, 8] ** 2)
    nac = S[:, 12]
    vmin, vmax = scenario.corridor_limits(nac)
    margin = np.minimum(V - vmin, vmax - V)
    i90 = np.flatnonzero(nac >= 90.0 - 1e-6)
    back = bool(i90.size and np.any(nac[i90[0]:] <= nac[0] + 1e-6))
    return {"finished": bool(n == scenario.n_steps), "nacelle_start_deg": float(nac[0]),
            "nacelle_max_deg": float(nac.max()), "nacelle_end_deg": float(nac[-1]),
            "reached_airplane_mode": bool(i90.size > 0), "returned": back,
            "corridor_violation_steps": int(np.sum(margin < 0)), "min_corridor_margin_mps": float(margin.min()),
            "airspeed_range_mps": [float(V.min()), float(V.max())],
            "height_error_max_m": float(np.max(np.abs(S[:, 11] - scenario.height_m))),
            "complete": bool(n == scenario.n_steps and i90.size > 0 and back and np.all(margin >= 0))}
