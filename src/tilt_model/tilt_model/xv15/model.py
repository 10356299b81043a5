"""The XV-15 plant: x-dot = F(x, u) of eq. (14), assembled from sections 2.1.1-2.1.3.

Inputs (18): states [p, q, r, phi, theta, psi, u, v, w] (rad/s, rad, m/s) and controls
[delta_col, delta_dcol, delta_lat, delta_lon, delta_dlon, delta_ail, delta_ele, delta_rud,
delta_IS] (deg).  Outputs (9): the state derivatives.

Rotor geometry: the nacelle angle delta_IS (0 helicopter, 90 airplane) tilts each mast
forward about the pylon pivot; the thrust axis in body axes is
t = (sin d, 0, -cos d) and the hub sits at pivot + L_mast t.  The rotor frame (see
rotor.py) has z_h = -t, x_h = (cos d, 0, sin d), y_h = body y.

Rotation: right rotor counter-clockwise seen from the thrust side, left rotor clockwise
[ASM] (advancing blades outboard in helicopter mode); the left rotor is computed as the
mirror image (about the hub x-z plane) of a counter-clockwise rotor.

Mixing law (rad), with a the forward tilt and b the rightward tilt commanded of a disc:
    theta0_R = col - dcol           theta0_L = col + dcol     (dcol > 0: roll right)
    a_R      = lon - dlon           a_L      = lon + dlon     (lon > 0: discs forward,
                                                               dlon > 0: nose right)
    b_R = b_L = lat                                           (lat > 0: discs right)
and in the counter-clockwise frame of each rotor theta1s = -a, theta1c = -b (right),
theta1c = +b (left, mirrored), i.e. first-harmonic feathering 90 deg ahead of the
wanted tilt.  delta_col is the blade pitch at 0.75 R.
"""
from __future__ import annotations

import numpy as np

from ..plant import Plant, Variable
from . import airframe, eom, rotor
from . import params as P

STATE_NAMES = ("p", "q", "r", "phi", "theta", "psi", "u", "v", "w")
CONTROL_NAMES = ("delta_col", "delta_dcol", "delta_lat", "delta_lon", "delta_dlon",
                 "delta_ail", "delta_ele", "delta_rud", "delta_IS")
OUTPUT_NAMES = tuple(n + "_dot" for n in STATE_NAMES)

_PIVOT = np.array(P.station_to_body_m(P.PIVOT_FS_IN, P.PIVOT_BL_IN, P.PIVOT_WL_IN))
PIVOT_R_M = _PIVOT
PIVOT_L_M = _PIVOT * np.array([1.0, -1.0, 1.0])
F_SCALE = P.RHO_KGM3 * np.pi * P.RADIUS_M**2 * (P.OMEGA_RADPS * P.RADIUS_M) ** 2
M_SCALE = F_SCALE * P.RADIUS_M
OMEGA_R = P.OMEGA_RADPS * P.RADIUS_M


def _to_hub(vb, cd, sd):
    """body -> rotor frame (C^T v)."""
    return np.stack([cd * vb[:, 0] + sd * vb[:, 2], vb[:, 1], -sd * vb[:, 0] + cd * vb[:, 2]], axis=1)


def _to_body(vh, cd, sd):
    """rotor frame -> body (C v), C = [[cos d, 0, -sin d], [0, 1, 0], [sin d, 0, cos d]]."""
    return np.stack([cd * vh[:, 0] - sd * vh[:, 2], vh[:, 1], sd * vh[:, 0] + cd * vh[:, 2]], axis=1)


def configuration_schedule(nacelle_deg):
    """The actuator-level plant's configuration by nacelle angle (params.CONFIG_NACELLE_DEG):
    (rotor speed rpm, flap deg) -- 565 rpm and flaps 40 (flaperons 25) in helicopter and
    conversion mode, 458 rpm and flaps 0 in airplane mode, a smoothstep between."""
    lo, hi = P.CONFIG_NACELLE_DEG
    x = np.clip((np.asarray(nacelle_deg, dtype=float) - lo) / (hi - lo), 0.0, 1.0)
    c = x * x * (3.0 - 2.0 * x)
    rpm = P.OMEGA_RPM + c * (P.OMEGA_AIRPLANE_RPM - P.OMEGA_RPM)
    return rpm, (1.0 - c) * P.FLAP_CONVERSION_DEG


def evaluate_full(X: np.ndarray, grid: rotor.RotorGrid = rotor.GRID, *, rpm=None, flap_deg=None,
                  lat_prog_deg=None, inflow_guess=None):
    """Core model on a validated (N, 18) array: returns (xdot (N,9), ok (N,), details).

    ``rpm`` (rotor speed, the governor's selected rpm held: quasi-steady governor) and
    ``flap_deg`` (flap setting, flaperons at 25/40 of it) per point or scalar; by default
    the :func:`configuration_schedule` of the nacelle angle.  ``lat_prog_deg``: the
    programmed lateral cyclic (controls.lateral_programme), the same first-harmonic
    feathering theta1c in each rotor's own frame (mirror-symmetric, so it tilts the discs
    outboard / inboard together, unlike delta_lat); it adds to theta1c of each rotor in
    the counter-clockwise frame of rotor.py. ``inflow_guess`` ``(2N, 3)``: a starting inflow
    per rotor (right rotors, then left), e.g. ``details["rotor"]["lambda"]`` of the last
    call of a simulation (rotor.solve_rotor)."""
    X = np.asarray(X, dtype=float)
    N = X.shape[0]
    states = X[:, :9]
    om = X[:, 0:3]
    V = X[:, 6:9]
    ctl = np.radians(X[:, 9:18])
    col, dcol, lat, lon, dlon, ail, ele, rud, nac = ctl.T
    if rpm is None or flap_deg is None:
        rpm_s, flap_s = configuration_schedule(X[:, 17])
        rpm = rpm_s if rpm is None else rpm
        flap_deg = flap_s if flap_deg is None else flap_deg
    rpm = np.broadcast_to(np.asarray(rpm, dtype=float), (N,))
    flap_deg = np.broadcast_to(np.asarray(flap_deg, dtype=float), (N,))
    lprog = 0.0 if lat_prog_deg is None else np.radians(np.broadcast_to(np.asarray(lat_prog_deg, float), (N,)))
    Om = rpm * (np.pi / 30.0)  # rad/s per point
    OMR = Om * P.RADIUS_M
    f_scale = (P.RHO_KGM3 * np.pi * P.RADIUS_M**2) * OMR * OMR
    m_scale = f_scale * P.RADIUS_M
    nu2m1 = 2.0 * P.HUB_SPRING_NMPRAD / (P.N_BLADES * P.BLADE_FLAP_INERTIA_KGM2 * Om * Om)
    k_stop = 0.5 * P.N_BLADES * P.BLADE_FLAP_INERTIA_KGM2 * Om * Om  # eq. 9 units -> N m
    sd, cd = np.sin(nac), np.cos(nac)
    t = np.stack([sd, np.zeros(N), -cd], axis=1)  # thrust axis in body axes
    hubs = (PIVOT_R_M[None] + P.MAST_LENGTH_M * t, PIVOT_L_M[None] + P.MAST_LENGTH_M * t)
    mirror_v = np.array([1.0, -1.0, 1.0])
    mirror_w = np.array([-1.0, 1.0, -1.0])
    st_parts = []
    for i, hub in enumerate(hubs):
        Vh = _to_hub(V + airframe._cross(om, hub), cd, sd)
        wh = _to_hub(om, cd, sd)
        if i == 1:  # left rotor: mirror image of a counter-clockwise rotor
            Vh = Vh * mirror_v
            wh = wh * mirror_w
        sgn_b = -1.0 if i == 0 else 1.0
        a_tilt = lon - dlon if i == 0 else lon + dlon
        st_parts.append({
            "mu_x": Vh[:, 0] / OMR, "mu_y": Vh[:, 1] / OMR, "mu_z": Vh[:, 2] / OMR,
            "p_bar": wh[:, 0] / Om, "q_bar": wh[:, 1] / Om,
            "r_bar": wh[:, 2] / Om,
            "theta0": col - dcol if i == 0 else col + dcol,
            "theta1c": sgn_b * lat + lprog, "theta1s": -a_tilt, "nu2_minus_1": nu2m1,
        })
    st = {k: np.concatenate([st_parts[0][k], st_parts[1][k]]) for k in st_parts[0]}
    ro = rotor.solve_rotor(st, grid=grid, inflow_guess=inflow_guess)
    F = np.zeros((N, 3))
    Mo = np.zeros((N, 3))
    wakes = []
    rotor_forces = []
    for i, hub in enumerate(hubs):
        sl = slice(i * N, (i + 1) * N)
        Fh = np.stack([-ro["C_H"][sl], ro["C_S"][sl], -ro["C_T"][sl]], axis=1) * f_scale[:, None]
        b1c, b1s = ro["beta"][sl, 0], ro["beta"][sl, 1]
        # gimbaled hub: the shaft carries the hub-spring moment of the disc tilt, the
        # flapping stop's moment when a disc is on it (rotor.flap_stop) and the torque
        mc = P.HUB_SPRING_NMPRAD * b1c + k_stop * ro["stop_moment"][sl, 0]
        ms = P.HUB_SPRING_NMPRAD * b1s + k_stop * ro["stop_moment"][sl, 1]
        Mh = np.stack([-ms, -mc, ro["C_Q"][sl] * m_scale], axis=1)
        if i == 1:
            Fh = Fh * mirror_v
            Mh = Mh * mirror_w
        Fb = _to_body(Fh, cd, sd)
        Mb = _to_body(Mh, cd, sd) + airframe._cross(hub, Fb)
        F += Fb
        Mo += Mb
        rotor_forces.append((Fb, Mb))
        # rotor wake at the wing panel: 2 v_i along -t, on the immersed fraction, reduced
        # by wake skew tan(chi) = mu / lambda over the disc-to-wing distance
        lam0 = ro["lambda"][sl, 0]
        lam_t = lam0 - st["mu_z"][sl]
        mu2 = st["mu_x"][sl] ** 2 + st["mu_y"][sl] ** 2
        hr2 = (P.WAKE_WING_DISTANCE_M / P.RADIUS_M) ** 2
        eta = P.WAKE_WING_FRACTION * lam_t**2 / (lam_t**2 + mu2 * hr2 + 1e-12)
        vw = P.WAKE_VELOCITY_FACTOR * lam0 * OMR * eta
        wakes.append(-vw[:, None] * t)
    Fa, Ma, ainfo = airframe.airframe_loads(V, om, ail, ele, rud, wakes[0], wakes[1], flap_deg=flap_deg)
    F += Fa
    Mo += Ma
    xdot = eom.state_derivative(states, F, Mo, nac)
    conv = ro["converged"]
    ok = conv[:N] & conv[N:] & np.all(np.isfinite(xdot), axis=1)
    details = {
        "rotor": ro, "force_N": F, "moment_Nm": Mo, "airframe_force_N": Fa,
        "airframe_moment_Nm": Ma, "rotor_R": rotor_forces[0], "rotor_L": rotor_forces[1],
        "thrust_R_N": ro["C_T"][:N] * f_scale, "thrust_L_N": ro["C_T"][N:] * f_scale,
        "torque_R_Nm": ro["C_Q"][:N] * m_scale, "torque_L_Nm": ro["C_Q"][N:] * m_scale,
        "power_W": (ro["C_Q"][:N] + ro["C_Q"][N:]) * m_scale * Om,
        "flapping_R_rad": np.hypot(ro["beta"][:N, 0], ro["beta"][:N, 1]),
        "flapping_L_rad": np.hypot(ro["beta"][N:, 0], ro["beta"][N:, 1]),
        "at_flap_stop": ro["at_stop"][:N] | ro["at_stop"][N:],
        "rpm": rpm, "flap_deg": flap_deg,
        "alpha_wing_rad": ainfo["alpha_wing_rad"], "n_points": N,
    }
    return xdot, ok, details


def rotor_thrust_breakdown(X, **config) -> dict:
    """Per point: each rotor's thrust (N), C_T, C_T/sigma, flapping, inflow and totals
    (``config``: rpm / flap_deg of :func:`evaluate_full`)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    xdot, ok, d = evaluate_full(X, **config)
    N = X.shape[0]
    ro = d["rotor"]
    return {
        "thrust_right_N": d["thrust_R_N"], "thrust_left_N": d["thrust_L_N"],
        "thrust_total_N": d["thrust_R_N"] + d["thrust_L_N"],
        "C_T_right": ro["C_T"][:N], "C_T_left": ro["C_T"][N:],
        "CT_over_sigma": 0.5 * (ro["C_T"][:N] + ro["C_T"][N:]) / P.SOLIDITY,
        "torque_right_Nm": d["torque_R_Nm"], "torque_left_Nm": d["torque_L_Nm"],
        "power_total_W": d["power_W"], "rpm": d["rpm"], "at_flap_stop": d["at_flap_stop"],
        "beta1c_right_rad": ro["beta"][:N, 0], "beta1s_right_rad": ro["beta"][:N, 1],
        "lambda_right": ro["lambda"][:N], "lambda_left": ro["lambda"][N:],
        "inflow_iterations": np.maximum(ro["iterations"][:N], ro["iterations"][N:]),
        "airframe_force_N": d["airframe_force_N"], "alpha_wing_rad": d["alpha_wing_rad"],
        "weight_N": P.MASS_KG * P.G_MPS2, "ok": ok,
    }


def _deg_var(name, rng, desc):
    return Variable(name, "deg", rng[0], rng[1], desc)


class XV15Plant(Plant):
    """Bell XV-15 flight dynamics, the paper's section 2.1: x-dot = F(x, u), eq. (14)."""

    name = "xv15"
    description = ("XV-15 tiltrotor 6-DoF model: BET rotors with quasi-steady Pitt-Peters "
                   "inflow and gimbal flapping, component airframe, eq. (13)")
    inputs = (
        Variable("p", "rad/s", -3.0, 3.0, "body roll rate"),
        Variable("q", "rad/s", -3.0, 3.0, "body pitch rate (nose up +)"),
        Variable("r", "rad/s", -3.0, 3.0, "body yaw rate (nose right +)"),
        Variable("phi", "rad", -np.pi / 3, np.pi / 3, "roll angle"),
        Variable("theta", "rad", -np.pi / 3, np.pi / 3, "pitch angle"),
        Variable("psi", "rad", -np.pi, np.pi, "heading"),
        Variable("u", "m/s", -20.0, 140.0, "body x velocity"),
        Variable("v", "m/s", -30.0, 30.0, "body y velocity"),
        Variable("w", "m/s", -30.0, 30.0, "body z velocity (down +)"),
        _deg_var("delta_col", P.DELTA_COL_RANGE_DEG, "collective pitch at 0.75R, both rotors"),
        _deg_var("delta_dcol", P.DELTA_DCOL_RANGE_DEG, "differential collective (+: left rotor up, roll right)"),
        _deg_var("delta_lat", P.DELTA_LAT_RANGE_DEG, "lateral cyclic (+: discs tilt right)"),
        _deg_var("delta_lon", P.DELTA_LON_RANGE_DEG, "longitudinal cyclic (+: discs tilt forward, nose down)"),
        _deg_var("delta_dlon", P.DELTA_DLON_RANGE_DEG, "differential longitudinal cyclic (+: nose right)"),
        _deg_var("delta_ail", P.DELTA_AIL_RANGE_DEG, "flaperon/aileron (+: roll right)"),
        _deg_var("delta_ele", P.DELTA_ELE_RANGE_DEG, "elevator (+: trailing edge down, nose down)"),
        _deg_var("delta_rud", P.DELTA_RUD_RANGE_DEG, "rudder (+: nose right)"),
        _deg_var("delta_IS", P.DELTA_IS_RANGE_DEG, "nacelle angle (0 helicopter, 90 airplane)"),
    )
    outputs = (
        Variable("p_dot", "rad/s^2"), Variable("q_dot", "rad/s^2"), Variable("r_dot", "rad/s^2"),
        Variable("phi_dot", "rad/s"), Variable("theta_dot", "rad/s"), Variable("psi_dot", "rad/s"),
        Variable("u_dot", "m/s^2"), Variable("v_dot", "m/s^2"), Variable("w_dot", "m/s^2"),
    )
    #: points per call of the core (bounds its memory: about 5.7 kB per point, 93 MB for a
    #: full chunk; the blade-element arrays are blocked separately, rotor.BET_BLOCK)
    chunk = 16384
    #: smallest batch worth sending to worker processes
    parallel_min = 2048

    def __init__(self, workers: int = 1, inputs: str = "actuator"):
        # Threads do not help (numpy holds the GIL between the many small operations);
        # ``workers`` > 1 evaluates batches of at least ``parallel_min`` points on that many
        # processes (tilt_model.xv15.parallel), bit-identical to one process (every point's
        # numbers are independent of the batch it is computed in).
        #
        # ``inputs="pilot"``: the cockpit level (xv15.controls): the nine states, then the
        # longitudinal / lateral stick and pedals (in), power lever (in), the governor's
        # collective (deg), nacelle angle, flap setting (deg) and selected rpm, mapped
        # through the XV-15's mixer onto the nine actuator controls of eq. (14).
        if int(workers) < 1:
            raise ValueError("workers must be at least 1")
        if inputs not in ("actuator", "pilot"):
            raise ValueError(f"inputs must be 'actuator' or 'pilot', got {inputs!r}")
        self.workers = int(workers)
        self.level = inputs
        if inputs == "pilot":
            if self.workers > 1:
                raise ValueError("workers > 1 is available at the actuator level only")
            self.inputs = PILOT_INPUTS
            self.name = "xv15-pilot"
            self.description = self.description + "; pilot controls through the XV-15 mixer"

    def _chunk_eval(self, X):
        if self.level == "pilot":
            from .controls import pilot_to_actuator
            Xa, cfg = pilot_to_actuator(X)
            y, ok, _ = evaluate_full(Xa, **cfg)
            return y, ok
        y, ok, _ = evaluate_full(X)
        return y, ok

    def _evaluate(self, x):
        N = x.shape[0]
        if self.workers > 1 and N >= self.parallel_min:
            from .parallel import evaluate_parallel

            return evaluate_parallel(x, len(self.outputs), self.workers, _evaluate_one_process)
        if N <= self.chunk:
            return self._chunk_eval(x)
        res = [self._chunk_eval(x[i:i + self.chunk]) for i in range(0, N, self.chunk)]
        return np.concatenate([r[0] for r in res]), np.concatenate([r[1] for r in res])


def _pilot_inputs():
    from . import controls as C
    return XV15Plant.inputs[:9] + (
        Variable("stick_lon_in", "in", -C.STICK_LON_IN, C.STICK_LON_IN, "longitudinal stick (+: forward, nose down)"),
        Variable("stick_lat_in", "in", -C.STICK_LAT_IN, C.STICK_LAT_IN, "lateral stick (+: right, roll right)"),
        Variable("pedal_in", "in", -C.PEDAL_IN, C.PEDAL_IN, "rudder pedals (+: right, nose right)"),
        Variable("power_lever_in", "in", 0.0, C.POWER_LEVER_IN, "power lever (collective), phased out to airplane mode"),
        Variable("gov_col_deg", "deg", C.GOV_COL_RANGE_DEG[0], C.GOV_COL_RANGE_DEG[1],
                 "rpm governor's collective (its state; held at trim in a field)"),
        _deg_var("delta_IS", P.DELTA_IS_RANGE_DEG, "nacelle angle (0 helicopter, 90 airplane)"),
        Variable("flap_deg", "deg", 0.0, P.FLAP_CONVERSION_DEG, "flap setting, flaperons at 25/40 of it (40 conversion, 0 airplane)"),
        Variable("rpm", "rpm", 400.0, 600.0, "selected rotor speed (565 conversion, 458 airplane)"),
    )


PILOT_INPUTS = _pilot_inputs()


def _evaluate_one_process(x):
    """One process's share of a ``workers`` > 1 batch (called in the pool's workers)."""
    return XV15Plant(workers=1)._evaluate(x)
