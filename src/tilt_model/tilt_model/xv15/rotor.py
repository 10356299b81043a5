"""Section 2.1.1: one rotor by blade element theory (eqs. 1-2), quasi-steady Pitt-Peters
inflow (eqs. 3-5) and quasi-steady gimbal flapping in multi-blade coordinates (eqs. 6-9).

Everything is vectorized over M rotors (two per flight condition).  The rotor is
computed in its own *standard* frame: a counter-clockwise rotor seen from the thrust side
("above"), hub axes x forward (toward the nose in helicopter mode), y right, z along the
mast away from the thrust, azimuth psi measured from the aft (downstream) blade position
in the direction of rotation, flap beta positive toward the thrust side.  The
clockwise rotor is mapped into this frame by a mirror image about the hub x-z plane
(model.py), so both rotors run through exactly the same code.

Non-dimensional quantities are per Omega R (velocities), Omega (rates),
rho pi R^2 (Omega R)^2 (forces) and rho pi R^2 (Omega R)^2 R (moments).

Velocities at a blade element (small flap angles, as in eq. 6):
  u_T = r (1 - r_bar) + mu_x sin(psi) + mu_y cos(psi)                 (toward the leading edge)
  u_P = mu_z - lambda(r, psi) + r (p sin psi + q cos psi) - r beta' + beta (mu_y sin psi - mu_x cos psi)
  (u_P is the up-flow through the disc, so alpha = theta + atan2(u_P, u_T))
"""
from __future__ import annotations

import threading

import numpy as np

from . import params as P

_K15PI64 = 15.0 * np.pi / 64.0


class RotorGrid:
    """Azimuth stations (K) and radial Gauss points between root cutout and tip loss."""

    def __init__(self, n_azimuth: int = P.N_AZIMUTH, n_radial: int = P.N_RADIAL,
                 n_radial_flap: int = P.N_RADIAL_FLAP):
        self.K = int(n_azimuth)
        psi = 2.0 * np.pi * np.arange(self.K) / self.K
        self.cos = np.cos(psi)
        self.sin = np.sin(psi)
        r0, r1 = P.ROOT_CUTOUT, P.TIP_LOSS

        def gauss(n):
            x, w = np.polynomial.legendre.leggauss(int(n))
            return 0.5 * (r1 - r0) * x + 0.5 * (r1 + r0), 0.5 * (r1 - r0) * w

        self.r, self.w = gauss(n_radial)
        self.wr = self.w * self.r
        self.W = np.stack([self.w, self.wr, self.wr * self.r], axis=1)  # (J, 3)
        self.r_f, self.w_f = gauss(n_radial_flap)
        # the linear-aerodynamics flap integrand of eq. (6) holds harmonics up to 4 in psi,
        # so 6 azimuth stations integrate it exactly (discrete orthogonality below K)
        self.K_f = 6
        psi_f = 2.0 * np.pi * np.arange(self.K_f) / self.K_f
        self.cos_f, self.sin_f = np.cos(psi_f), np.sin(psi_f)
        self.twist = P.TWIST_RAD * (self.r - 0.75)  # linear twist about the 0.75R reference
        self.twist_f = P.TWIST_RAD * (self.r_f - 0.75)


GRID = RotorGrid()
_TLS = threading.local()


def _workspace(m, K, J):
    """Per-thread scratch arrays (M, K, J) for the blade element pass (no fresh
    allocations per pass: large temporaries would be mmapped and page-faulted each time)."""
    key = (K, J)
    ws = getattr(_TLS, "ws", None)
    if ws is None or ws[0] != key or ws[1] < m:
        cap = max(m, 512)
        _TLS.ws = ws = (key, cap, [np.empty((cap, K, J)) for _ in range(12)])
    return [b[:m] for b in ws[2]]

#: rotor constants
SIGMA = P.SOLIDITY
A0 = P.LIFT_SLOPE_PER_RAD
GAMMA = P.LOCK_NUMBER
KP = np.tan(P.DELTA3_RAD)  # pitch-flap coupling: theta = theta_control - KP * beta_cyclic
# eq. (6) stiffness of the cyclic flap modes of a gimbaled rotor: the hub spring acts on
# the tip-path-plane tilt, K_hub = (N_b / 2) K_beta per blade -> nu^2 - 1 for cyclic
NU2_MINUS_1 = 2.0 * P.HUB_SPRING_NMPRAD / (P.N_BLADES * P.BLADE_FLAP_INERTIA_KGM2 * P.OMEGA_RADPS**2)
_XS = P.BLADE_CLMAX / (0.75 * (1.0 / 3.0) ** 0.25)  # peak of x / (1 + (x/x_s)^4) is 0.5699 x_s
BETA0 = P.PRECONE_RAD  # gimbal: coning fixed at the precone (row 1 of Pi is the identity)


def _project(f, w, grid):
    """(2/K) sum_k [cos, sin](psi_k) sum_j w_j f[:, k, j] -> (M, 2) first harmonics
    (on the flap-integral azimuth set)."""
    g = f @ w  # (M, K_f)
    return np.stack([g @ grid.cos_f, g @ grid.sin_f], axis=1) * (2.0 / grid.K_f)


def flapping_coefficients(mu_x, mu_y, mu_z, p_bar, q_bar, r_bar, theta0, theta1c, theta1s,
                          grid: RotorGrid = GRID):
    """Eqs. (6)-(9): quasi-steady cyclic flap as an affine function of the inflow.

    With linear aerodynamics (eq. 6 as printed) the right-hand side Sigma is affine in
    beta_MBC and in [lambda0, lambda1c, lambda1s]; the radial integral is done with 3
    Gauss points over [r0, r1] (exact for the polynomial integrand) and the azimuthal
    harmonic balance over the K stations (exact up to harmonic K-1).  Returns
    (beta_base (M,2), B (M,2,3)) with [beta1c, beta1s] = beta_base + B @ lambda, and the
    same linear-aerodynamics [C_T, C_Ls, C_Mc] = c0 + Cl @ lambda (flapping included),
    which gives the inflow iteration its starting point.
    """
    c = grid.cos_f[None, :, None]
    s = grid.sin_f[None, :, None]
    r = grid.r_f[None, None, :]
    mx, my, mz = mu_x[:, None, None], mu_y[:, None, None], mu_z[:, None, None]
    uT = r * (1.0 - r_bar[:, None, None]) + mx * s + my * c
    th = (theta0[:, None, None] + grid.twist_f[None, None, :]
          + theta1c[:, None, None] * c + theta1s[:, None, None] * s)
    uP0 = mz + r * (p_bar[:, None, None] * s + q_bar[:, None, None] * c) + BETA0 * (my * s - mx * c)
    wr = grid.w_f * grid.r_f  # flap moment arm r in the integral of eq. (6)
    f0 = uT * uT * th + uT * uP0
    fl = (-uT, -uT * r * c, -uT * r * s)  # d integrand / d [lambda0, lambda1c, lambda1s]
    F_theta = _project(f0, wr, grid)  # (M, 2)
    G = np.stack([_project(f, wr, grid) for f in fl], axis=2)  # (M, 2, 3): d/d lambda
    inplane = my * s - mx * c  # d u_P / d beta (in-plane wind along the flapped blade)
    f1 = -KP * uT * uT * c + uT * (r * s + c * inplane)  # coefficient of beta1c
    f2 = -KP * uT * uT * s + uT * (-r * c + s * inplane)  # coefficient of beta1s
    A = np.stack([_project(f1, wr, grid), _project(f2, wr, grid)], axis=2)  # (M, 2, 2)
    # eq. (9): Pi beta = Sigma, with Pi = (nu^2 - 1) I for the cyclic rows (gimbal spring
    # + centrifugal) and the aerodynamic part of Sigma that depends on beta moved left:
    #   [(nu^2-1) I - gamma/2 A] beta = [2 p, -2 q] + gamma/2 (F_theta + G lambda)
    h = 0.5 * GAMMA
    Pm = NU2_MINUS_1 * np.eye(2)[None] - h * A
    det = Pm[:, 0, 0] * Pm[:, 1, 1] - Pm[:, 0, 1] * Pm[:, 1, 0]
    inv = np.empty_like(Pm)
    inv[:, 0, 0] = Pm[:, 1, 1] / det
    inv[:, 1, 1] = Pm[:, 0, 0] / det
    inv[:, 0, 1] = -Pm[:, 0, 1] / det
    inv[:, 1, 0] = -Pm[:, 1, 0] / det
    rhs = np.stack([2.0 * p_bar, -2.0 * q_bar], axis=1) + h * F_theta  # gyroscopic + aero
    beta_base = np.einsum("mij,mj->mi", inv, rhs)
    B = h * (inv @ G)
    # linear-aero loads: C_T from the mean of the integrand (weight w), the lift moments
    # from the harmonics of eq. (6)'s integrand: C_Mc = sigma a/4 F_c, C_Ls = sigma a/4 F_s
    wf = grid.w_f
    mean0 = (f0 @ wf).mean(axis=1)
    meanl = np.stack([(f @ wf).mean(axis=1) for f in fl], axis=1)  # (M, 3)
    meanb = np.stack([(f1 @ wf).mean(axis=1), (f2 @ wf).mean(axis=1)], axis=1)  # (M, 2)
    kT, kM = 0.5 * SIGMA * A0, 0.25 * SIGMA * A0
    F0 = F_theta + np.einsum("mij,mj->mi", A, beta_base)
    FL = G + (A @ B)
    c0 = np.stack([kT * (mean0 + np.sum(meanb * beta_base, axis=1)), kM * F0[:, 1], kM * F0[:, 0]], axis=1)
    Cl = np.stack([kT * (meanl + np.einsum("mi,mij->mj", meanb, B)), kM * FL[:, 1], kM * FL[:, 0]], axis=1)
    return beta_base, B, c0, Cl


def blade_element_pass(st, lam, beta, final: bool = False, grid: RotorGrid = GRID, Bl=None):
    """Eqs. (1)-(2) on the (M, K, radial) grid.

    ``st``: dict of (M,) arrays (mu_x, mu_y, mu_z, p_bar, q_bar, r_bar, theta0, theta1c,
    theta1s); ``lam``: (M,3) [lambda0, lambda1c, lambda1s] (lambda0 the uniform induced
    part); ``beta``: (M,2) [beta1c, beta1s].  Returns C_T, C_Ls, C_Mc (first-harmonic lift
    moments, positive for lift on the psi=90 / psi=0 side) and, when ``final``, C_H, C_S, C_Q.
    With ``Bl`` (M,2,3) = d beta / d lambda it also returns ``dC`` (M,3,3), the exact
    derivative of [C_T, C_Ls, C_Mc] with respect to lambda (flapping included), for the
    Newton step of the inflow iteration.
    """
    c, s = grid.cos[None, :], grid.sin[None, :]
    b1c, b1s = beta[:, 0:1], beta[:, 1:2]
    beta_k = BETA0 + b1c * c + b1s * s  # (M, K) eq. (7): beta_i = T_beta beta_MBC
    dbeta_k = -b1c * s + b1s * c
    mx, my = st["mu_x"][:, None], st["mu_y"][:, None]
    inpl = my * s - mx * c
    th_k = (st["theta0"][:, None] + (st["theta1c"][:, None] - KP * b1c) * c
            + (st["theta1s"][:, None] - KP * b1s) * s)
    A_k = st["mu_z"][:, None] - lam[:, 0:1] + beta_k * inpl
    B_k = (st["p_bar"][:, None] * s + st["q_bar"][:, None] * c
           - lam[:, 1:2] * c - lam[:, 2:3] * s - dbeta_k)
    m, K, J = lam.shape[0], grid.K, grid.r.size
    ws = _workspace(m, K, J)
    uT, uP, U2, U, alpha, x, y4, cl, cd, fp, t1, t2 = ws
    r = grid.r[None, None, :]
    np.add((r * (1.0 - st["r_bar"][:, None, None])), (mx * s + my * c)[:, :, None], out=uT)
    np.multiply(r, B_k[:, :, None], out=uP)
    uP += A_k[:, :, None]
    np.multiply(uT, uT, out=U2)
    np.multiply(uP, uP, out=t1)
    U2 += t1
    np.sqrt(U2, out=U)
    np.arctan2(uP, uT, out=alpha)
    np.add(th_k[:, :, None], grid.twist[None, None, :], out=t1)
    alpha += t1
    # blade section: linear lift a0 alpha with a smooth stall, cl = x / (1 + (x/x_s)^4),
    # x = a0 alpha, whose peak is CLMAX (x_s = CLMAX / 0.5699), and a parabolic drag polar
    np.multiply(alpha, A0, out=x)
    np.multiply(x, 1.0 / _XS, out=y4)
    y4 *= y4
    y4 *= y4
    y4 += 1.0  # 1 + (x/x_s)^4
    np.divide(x, y4, out=cl)
    np.multiply(alpha, alpha, out=cd)
    cd *= P.BLADE_CD2
    cd += P.BLADE_CD0
    np.multiply(cl, uT, out=fp)
    np.multiply(cd, uP, out=t1)
    fp += t1
    fp *= U  # eq. (2): dF_p / (1/2 rho c (Omega R)^2)
    cosb = np.cos(beta_k)
    k = SIGMA / (2.0 * grid.K)
    FW = fp @ grid.W  # (M, K, 3) radial integrals with weights w, w r, w r^2
    fp_w, fp_wr = FW[:, :, 0], FW[:, :, 1]
    out = {
        "C_T": k * np.sum(fp_w * cosb, axis=1),  # eq. (1) T
        "C_Ls": k * np.sum(fp_wr * s, axis=1),  # lift moment, sin psi side
        "C_Mc": k * np.sum(fp_wr * c, axis=1),  # lift moment, cos psi side
    }
    if Bl is not None:
        # h = d fp / d alpha, g = d fp / d u_P (with theta held), in the buffers x, y4, t1, t2
        h, g = t2, x
        # d cl / d x = (1 - 3 (x/x_s)^4) / (1 + (x/x_s)^4)^2 = (4 - 3 y4) / y4^2
        np.multiply(y4, -3.0 * A0, out=t1)
        t1 += 4.0 * A0
        t1 /= y4
        t1 /= y4
        np.multiply(t1, uT, out=h)
        np.multiply(alpha, uP, out=t1)
        t1 *= 2.0 * P.BLADE_CD2
        h += t1
        h *= U
        np.multiply(fp, uP, out=g)
        np.multiply(h, uT, out=t1)
        g += t1
        g /= U2
        np.multiply(U, cd, out=t1)
        g += t1
        GW = g @ grid.W
        HW = h @ grid.W
        G0, G1, G2 = GW[:, :, 0], GW[:, :, 1], GW[:, :, 2]
        H0, H1 = HW[:, :, 0], HW[:, :, 1]
        dC = np.empty((lam.shape[0], 3, 3))
        for j in range(3):
            db = Bl[:, 0, j:j + 1] * c + Bl[:, 1, j:j + 1] * s  # d beta_k / d lambda_j
            ddb = -Bl[:, 0, j:j + 1] * s + Bl[:, 1, j:j + 1] * c
            dA = db * inpl - (1.0 if j == 0 else 0.0)
            dB = -ddb - (c if j == 1 else (s if j == 2 else 0.0))
            dth = -KP * db
            dC[:, 0, j] = k * np.sum(cosb * (G0 * dA + G1 * dB + H0 * dth), axis=1)
            m1 = G1 * dA + G2 * dB + H1 * dth
            dC[:, 1, j] = k * np.sum(s * m1, axis=1)
            dC[:, 2, j] = k * np.sum(c * m1, axis=1)
        out["dC"] = dC
    if final:
        ft = t1
        np.multiply(cd, uT, out=ft)
        np.multiply(cl, uP, out=U2)  # U2 no longer needed
        ft -= U2
        ft *= U  # eq. (2): dF_t
        FTW = ft @ grid.W
        ft_w = FTW[:, :, 0]
        sinb = np.sin(beta_k)
        out["C_H"] = k * np.sum(ft_w * s - fp_w * sinb * c, axis=1)  # eq. (1) H (aft +)
        out["C_S"] = k * np.sum(-ft_w * c - fp_w * sinb * s, axis=1)  # eq. (1) S (right +)
        out["C_Q"] = k * np.sum(FTW[:, :, 1] * cosb, axis=1)  # eq. (1) Q
    return out


def pitt_peters_matrix(st, lam0):
    """Eqs. (4)-(5): the quasi-steady Pitt-Peters map [C_T, C_Ls, C_Mc] -> [lambda0,
    lambda1c, lambda1s] in hub axes, (M, 3, 3), at the uniform induced inflow ``lam0``.

    The moment harmonics are rotated into the hub-wind frame (wake skew along the
    in-plane wind), L_nl applied with the mass-flow parameters V_T (column of C_T) and V
    (moment columns), and the result rotated back.  L_nl is used in the symmetric form of
    Peters & HaQuang (1988) with the moments written as first-harmonic lift moments
    (lift on the downstream side -> more inflow there), see docs/xv15-model.md.
    """
    mx, my, mz = st["mu_x"], st["mu_y"], st["mu_z"]
    mu2 = mx * mx + my * my
    mu = np.sqrt(mu2)
    lam_t = lam0 - mz  # resultant inflow lambda_m - mu_z (down through the disc)
    VT = np.maximum(np.sqrt(mu2 + lam_t * lam_t), 1e-6)
    V = np.maximum((mu2 + lam_t * (lam_t + lam0)) / VT, 1e-3)  # eq. (5)
    sa = np.clip(lam_t / VT, -0.999, 1.0)  # sin of the wake angle alpha
    tau = np.sqrt((1.0 - sa) / (1.0 + sa))
    pos = mu > 0
    muq = np.where(pos, mu, 1.0)
    cz = np.where(pos, mx / muq, 1.0)
    sz = np.where(pos, my / muq, 0.0)
    k1 = 0.5 / VT
    k2 = _K15PI64 * tau / V
    k3 = 4.0 / ((1.0 + sa) * V)
    k4 = _K15PI64 * tau / VT
    k5 = 4.0 * sa / ((1.0 + sa) * V)
    Lm = np.empty((mx.shape[0], 3, 3))
    Lm[:, 0, 0] = k1
    Lm[:, 0, 1] = -k2 * sz
    Lm[:, 0, 2] = k2 * cz
    Lm[:, 1, 0] = k4 * cz
    Lm[:, 1, 1] = (k3 - k5) * sz * cz
    Lm[:, 1, 2] = k5 * cz * cz + k3 * sz * sz
    Lm[:, 2, 0] = -k4 * sz
    Lm[:, 2, 1] = k5 * sz * sz + k3 * cz * cz
    Lm[:, 2, 2] = (k3 - k5) * sz * cz
    return Lm


def _solve3(J, R):
    """Batched 3x3 linear solve J x = R by Cramer's rule (M small systems)."""
    a, b, c = J[:, 0, 0], J[:, 0, 1], J[:, 0, 2]
    d, e, f = J[:, 1, 0], J[:, 1, 1], J[:, 1, 2]
    g, h, i = J[:, 2, 0], J[:, 2, 1], J[:, 2, 2]
    A_, B_, C_ = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A_ + b * B_ + c * C_
    r0, r1, r2 = R[:, 0], R[:, 1], R[:, 2]
    x0 = r0 * A_ + r1 * (c * h - b * i) + r2 * (b * f - c * e)
    x1 = r0 * B_ + r1 * (a * i - c * g) + r2 * (c * d - a * f)
    x2 = r0 * C_ + r1 * (b * g - a * h) + r2 * (a * e - b * d)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([x0, x1, x2], axis=1) / det[:, None]


def _newton_inflow(st, lam, C0, dC, lam_ref, n_iter):
    """n_iter Newton iterations of lambda = L_nl(lambda0) (C0 + dC (lambda - lam_ref))."""
    eps = 1e-7
    x = lam
    m = x.shape[0]
    st2 = {k: np.concatenate([st[k], st[k]]) for k in ("mu_x", "mu_y", "mu_z")}
    eye = np.eye(3)[None]
    for _ in range(n_iter):
        Cx = C0 + np.einsum("mij,mj->mi", dC, x - lam_ref)
        L2 = pitt_peters_matrix(st2, np.concatenate([x[:, 0], x[:, 0] + eps]))
        Lm = L2[:m]
        dLm = (L2[m:] - Lm) / eps
        R = x - np.einsum("mij,mj->mi", Lm, Cx)
        J = eye - Lm @ dC
        J[:, :, 0] -= np.einsum("mij,mj->mi", dLm, Cx)
        dx = _solve3(J, R)
        x = x - np.clip(np.where(np.isfinite(dx), dx, 0.0), -0.05, 0.05)
    return x


def _initial_lambda0(st):
    """Cheap start: uniform inflow from linear blade theory + momentum theory."""
    mx, my, mz = st["mu_x"], st["mu_y"], st["mu_z"]
    mu2 = mx * mx + my * my
    th = st["theta0"]
    lam0 = np.full_like(th, 0.05)
    for _ in range(8):
        CT = 0.5 * SIGMA * A0 * (th * (1.0 / 3.0 + 0.5 * mu2) + 0.5 * (mz - lam0))
        lt = lam0 - mz
        VT = np.sqrt(mu2 + lt * lt) + 1e-6
        f = lam0 - 0.5 * CT / VT
        df = 1.0 + 0.125 * SIGMA * A0 / VT + 0.5 * CT * lt / VT**3
        lam0 = lam0 - f / np.maximum(df, 0.5)
        lam0 = np.clip(lam0, -0.5, 0.5)
    return lam0


def solve_rotor(st, tol: float = P.INFLOW_TOL, max_iter: int = P.INFLOW_MAX_ITER,
                grid: RotorGrid = GRID):
    """Solve inflow (eqs. 3-5) and flapping (eq. 9) to convergence for every rotor.

    Per-rotor iteration: flapping from the current inflow (affine, exact), a blade
    element pass for the loads and the exact derivative of C_T and the lift moments with
    respect to the inflow, then a Newton step of eq. (4).  Each rotor stops when the Newton
    step (largest change of [lambda0, lambda1c, lambda1s]) is below ``tol``; its loads are
    those of that last pass.  Rotors still moving after ``max_iter`` passes (or non-finite)
    come back with ``converged=False``.
    """
    M = st["theta0"].shape[0]
    beta_base, Bl, c0, Cl = flapping_coefficients(st["mu_x"], st["mu_y"], st["mu_z"], st["p_bar"],
                                          st["q_bar"], st["r_bar"], st["theta0"],
                                          st["theta1c"], st["theta1s"], grid)
    # starting inflow: the same quasi-steady Pitt-Peters equations solved with the
    # linear-aerodynamics loads (affine in lambda), a few O(M) Newton iterations
    lam = np.zeros((M, 3))
    lam[:, 0] = _initial_lambda0(st)
    lam = _newton_inflow(st, lam, c0, Cl, np.zeros((M, 3)), 3)
    converged = np.zeros(M, dtype=bool)
    iters = np.zeros(M, dtype=int)
    out = {k: np.full(M, np.nan) for k in ("C_T", "C_Ls", "C_Mc", "C_H", "C_S", "C_Q")}
    lam_out = np.full((M, 3), np.nan)
    beta_out = np.full((M, 2), np.nan)
    dC_store = np.zeros((M, 3, 3))
    active = np.arange(M)
    for it in range(max_iter):
        if active.size == 0:
            break
        sub = {k: v[active] for k, v in st.items()}
        la = lam[active]
        Bs = Bl[active]
        beta = beta_base[active] + np.einsum("mij,mj->mi", Bs, la)
        # exact derivative on the first two passes; later passes (which only confirm the
        # quadratic convergence) reuse it: the chord step differs by O(|dJ| |R|) ~ 1e-13
        fresh = it < 2
        bet = blade_element_pass(sub, la, beta, True, grid, Bl=Bs if fresh else None)
        for k in out:
            out[k][active] = bet[k]
        lam_out[active] = la
        beta_out[active] = beta
        Ck = np.stack([bet["C_T"], bet["C_Ls"], bet["C_Mc"]], axis=1)
        if fresh:
            dC_store[active] = bet["dC"]
        dC = dC_store[active]
        # Newton step of the blade-element pass: solve lambda = L_nl(lambda0) C(lambda) with
        # C linearised about this pass (exact derivative dC), the nonlinearity of L_nl in
        # lambda0 (V_T, V, wake angle) kept in a few inner Newton iterations (O(M) each)
        x = _newton_inflow(sub, la, Ck, dC, la, 2 if it == 0 else 1)
        step = x - la
        change = np.max(np.abs(step), axis=1)
        finite = np.isfinite(change) & (np.abs(x[:, 0]) < 1.0) & np.isfinite(bet["C_T"])
        lam[active] = np.where(finite[:, None], x, la)
        iters[active] = it + 1
        done = finite & (change < tol)
        converged[active[done]] = True
        active = active[finite & ~done]
    out["lambda"] = lam_out
    out["beta"] = beta_out
    out["converged"] = converged
    out["iterations"] = iters
    return out
