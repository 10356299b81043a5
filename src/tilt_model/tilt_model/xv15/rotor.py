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
from .inflow import _matvec, _pitt_peters, _solve3, _wind_geometry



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
        self.r_f, self.w_f = gauss(n_radial_flap)
        # the linear-aerodynamics flap integrand of eq. (6) holds harmonics up to 4 in psi,
        # so 6 azimuth stations integrate it exactly (discrete orthogonality below K)
        self.K_f = 6
        psi_f = 2.0 * np.pi * np.arange(self.K_f) / self.K_f
        self.cos_f, self.sin_f = np.cos(psi_f), np.sin(psi_f)
        self.twist = P.TWIST_RAD * (self.r - 0.75)  # linear twist about the 0.75R reference
        self.twist_f = P.TWIST_RAD * (self.r_f - 0.75)
        # the same in the rotor-last layout of the passes: azimuth (K, 1), radial (J, 1)
        # and the radial weights as a (3, J) matrix for the integrals over r
        self.c_col, self.s_col = self.cos[:, None], self.sin[:, None]
        self.r_col, self.twist_col = self.r[:, None], self.twist[:, None]
        self.WT = np.stack([self.w, self.wr, self.wr * self.r])  # (3, J): weights w, w r, w r^2
        # flap integrals: radial weights [w r, w] (2, J_f), azimuthal first harmonics
        # (2/K_f)[cos, sin] (2, K_f)
        self.W_f = np.stack([self.w_f * self.r_f, self.w_f])
        self.HK_f = np.stack([self.cos_f, self.sin_f]) * (2.0 / self.K_f)
        self.WK = np.stack([self.cos, self.sin, self.cos * self.sin, self.sin**2, self.cos**2])


GRID = RotorGrid()
_TLS = threading.local()


def _workspace(m, K, J):
    """Per-thread scratch arrays (K, J, m), contiguous, for the blade element pass (no
    fresh allocations per pass: large temporaries would be mmapped and page-faulted)."""
    key = (K, J)
    ws = getattr(_TLS, "ws", None)
    if ws is None or ws[0] != key or ws[1] < m:
        cap = max(m, 512)
        _TLS.ws = ws = (key, cap, [np.empty(cap * K * J) for _ in range(12)])
    return [b[:K * J * m].reshape(K, J, m) for b in ws[2]]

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

# Layout: every array in the rotor code has the rotor index LAST -- (K, J, M) at the blade
# elements, (K, M) per azimuth station, (M,) per rotor -- so numpy's inner loops run along
# the M rotors, and every reduction (over r, over psi: sums along an axis or a fixed
# weight matrix times a (.., M) array) adds the same terms in the same order for every
# rotor.  A rotor's numbers therefore do not depend on which or how many rotors share its
# batch (tested bit for bit), with one exception: numpy takes another code path for a
# batch of ONE rotor (a matrix-vector product, a contiguous sum), so no function here
# ever runs on fewer than two rotors (solve_rotor and _blocked_pass pad a lone rotor
# to two).


def flapping_coefficients(mu_x, mu_y, mu_z, p_bar, q_bar, r_bar, theta0, theta1c, theta1s,
                          grid: RotorGrid = GRID, nu2_minus_1=None, return_pi: bool = False):
    """Eqs. (6)-(9): quasi-steady cyclic flap as an affine function of the inflow.

    With linear aerodynamics (eq. 6 as printed) the right-hand side Sigma is affine in
    beta_MBC and in [lambda0, lambda1c, lambda1s]; the radial integral is done with 3
    Gauss points over [r0, r1] (exact for the polynomial integrand) and the azimuthal
    harmonic balance over the K_f = 6 stations of the grid (exact: the integrand holds
    harmonics up to 4).  Returns (beta_base (M,2), B (M,2,3), c0 (M,3), Cl (M,3,3)) with
    [beta1c, beta1s] = beta_base + B @ lambda, and the same linear-aerodynamics
    [C_T, C_Ls, C_Mc] = c0 + Cl @ lambda (flapping included), which gives the inflow
    iteration its starting point.  ``nu2_minus_1`` (M,) is the cyclic flap stiffness at
    each rotor's speed (default: at the reference 565 rpm); with ``return_pi`` the flap
    matrix Pi (M, 2, 2) of eq. (9), beta moved left, comes back as a fifth value.
    """
    if nu2_minus_1 is None:
        nu2_minus_1 = NU2_MINUS_1
    c = grid.cos_f[:, None, None]  # (K_f, 1, 1)
    s = grid.sin_f[:, None, None]
    r = grid.r_f[None, :, None]  # (1, J_f, 1); per-rotor values broadcast as (M,)
    mx, my, mz = mu_x, mu_y, mu_z
    M = np.shape(mu_x)[0]
    Kf, Jf = grid.K_f, grid.r_f.size
    uT = r * (1.0 - r_bar) + (mx * s + my * c)
    th = ((theta0 + theta1c * c + theta1s * s) + grid.twist_f[None, :, None])
    uP0 = (mz + BETA0 * (my * s - mx * c)) + r * (p_bar * s + q_bar * c)
    inplane = my * s - mx * c  # d u_P / d beta (in-plane wind along the flapped blade)
    # the six integrands of eq. (6), stacked: the load with lambda = beta = 0, its
    # derivatives with respect to [lambda0, lambda1c, lambda1s], and the coefficients of
    # beta1c and beta1s
    F = np.empty((6, Kf, Jf, M))
    np.multiply(uT, th, out=F[0])
    F[0] += uP0
    F[0] *= uT
    np.negative(uT, out=F[1])
    np.multiply(F[1], r * c, out=F[2])
    np.multiply(F[1], r * s, out=F[3])
    uT2k = -KP * uT * uT
    F[4] = uT2k * c + uT * (r * s + c * inplane)
    F[5] = uT2k * s + uT * (-r * c + s * inplane)
    # radial integrals with the flap moment arm (w r) and for the thrust (w), then the
    # azimuthal first harmonics and means (fixed-order matrix products, layout note)
    Rad = np.matmul(grid.W_f, F.reshape(6 * Kf, Jf, M)).reshape(6, Kf, 2, M)
    H = np.matmul(grid.HK_f, Rad[:, :, 0])  # (6, 2, M): (2/K) sum cos / sin of the w r integral
    Mean = np.sum(Rad[:, :, 1], axis=1) * (1.0 / Kf)  # (6, M): mean of the w integral
    F_theta = H[0].T  # (M, 2)
    G = np.moveaxis(H[1:4], -1, 0).transpose(0, 2, 1)  # (M, 2, 3): d/d lambda
    A = np.moveaxis(H[4:6], -1, 0).transpose(0, 2, 1)  # (M, 2, 2)
    # eq. (9): Pi beta = Sigma, with Pi = (nu^2 - 1) I for the cyclic rows (gimbal spring
    # + centrifugal) and the aerodynamic part of Sigma that depends on beta moved left:
    #   [(nu^2-1) I - gamma/2 A] beta = [2 p, -2 q] + gamma/2 (F_theta + G lambda)
    h = 0.5 * GAMMA
    Pm = np.multiply.outer(np.broadcast_to(nu2_minus_1, (M,)), np.eye(2)) - h * A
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
    mean0 = Mean[0]
    meanl = Mean[1:4].T  # (M, 3)
    meanb = Mean[4:6].T  # (M, 2)
    kT, kM = 0.5 * SIGMA * A0, 0.25 * SIGMA * A0
    F0 = F_theta + np.einsum("mij,mj->mi", A, beta_base)
    FL = G + (A @ B)
    c0 = np.stack([kT * (mean0 + np.sum(meanb * beta_base, axis=1)), kM * F0[:, 1], kM * F0[:, 0]], axis=1)
    Cl = np.stack([kT * (meanl + np.einsum("mi,mij->mj", meanb, B)), kM * FL[:, 1], kM * FL[:, 0]], axis=1)
    if return_pi:
        return beta_base, B, c0, Cl, Pm
    return beta_base, B, c0, Cl


def flap_stop(beta, Bl=None, stop_rad: float = P.FLAP_STOP_RAD):
    """The gimbal's flapping stop as a hard limit of the quasi-steady flap solution.

    ``beta`` (M, 2) [beta1c, beta1s]: the free solution of eq. (9); a disc tilted more than
    ``stop_rad`` (the tilt magnitude sqrt(beta1c^2 + beta1s^2)) is brought back onto the
    stop along its own direction.  Returns (beta on the stop, at_stop (M,) bool, and with
    ``Bl`` (M, 2, 3) = d beta / d lambda the derivative of the limited beta: the scaled
    projection s (I - n n^T) Bl, n the tilt direction).  The moment the stop carries is
    Pi (beta_free - beta_stop) (model.py puts it on the hub with the spring's)."""
    mag = np.sqrt(beta[:, 0] ** 2 + beta[:, 1] ** 2)
    at = mag > stop_rad
    if not at.any():
        return beta, at, Bl
    sc = np.where(at, stop_rad / np.where(at, mag, 1.0), 1.0)
    out = beta * sc[:, None]
    if Bl is None:
        return out, at, None
    n = beta / np.where(at, mag, 1.0)[:, None]
    proj = np.eye(2)[None] - n[:, :, None] * n[:, None, :]
    Bo = np.where(at[:, None, None], sc[:, None, None] * (proj @ Bl), Bl)
    return out, at, Bo


def blade_element_pass(st, lam, beta, final: bool = False, grid: RotorGrid = GRID, Bl=None):
    """Eqs. (1)-(2) on the (K, radial, M) grid.

    ``st``: dict of (M,) arrays (mu_x, mu_y, mu_z, p_bar, q_bar, r_bar, theta0, theta1c,
    theta1s); ``lam``: (M,3) [lambda0, lambda1c, lambda1s] (lambda0 the uniform induced
    part); ``beta``: (M,2) [beta1c, beta1s].  Returns C_T, C_Ls, C_Mc (first-harmonic lift
    moments, positive for lift on the psi=90 / psi=0 side) and, when ``final``, C_H, C_S, C_Q.
    With ``Bl`` (M,2,3) = d beta / d lambda it also returns ``dC`` (M,3,3), the exact
    derivative of [C_T, C_Ls, C_Mc] with respect to lambda (flapping included), for the
    Newton step of the inflow iteration.  M must be at least 2 (see the layout note).
    """
    c, s = grid.c_col, grid.s_col  # (K, 1)
    b1c, b1s = beta[:, 0], beta[:, 1]
    beta_k = BETA0 + (b1c * c + b1s * s)  # (K, M) eq. (7): beta_i = T_beta beta_MBC
    dbeta_k = b1s * c - b1c * s
    mx, my = st["mu_x"], st["mu_y"]
    inpl = my * s - mx * c
    th_k = (st["theta0"] + (st["theta1c"] - KP * b1c) * c + (st["theta1s"] - KP * b1s) * s)
    A_k = (st["mu_z"] - lam[:, 0]) + beta_k * inpl
    B_k = (st["p_bar"] * s + st["q_bar"] * c) - (lam[:, 1] * c + lam[:, 2] * s) - dbeta_k
    m, K, J = lam.shape[0], grid.K, grid.r.size
    ws = _workspace(m, K, J)
    uT, uP, U2, U, alpha, x, y4, cl, cd, fp, t1, t2 = ws
    r = grid.r_col  # (J, 1)
    np.add((r * (1.0 - st["r_bar"]))[None], (mx * s + my * c)[:, None, :], out=uT)
    np.multiply(r, B_k[:, None, :], out=uP)
    uP += A_k[:, None, :]
    np.multiply(uT, uT, out=U2)
    np.multiply(uP, uP, out=t1)
    U2 += t1
    np.sqrt(U2, out=U)
    np.arctan2(uP, uT, out=alpha)
    np.add(th_k[:, None, :], grid.twist_col[None], out=t1)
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
    FW = np.matmul(grid.WT, fp)  # (K, 3, M) radial integrals with weights w, w r, w r^2
    fp_w, fp_wr = FW[:, 0], FW[:, 1]
    out = {
        "C_T": k * np.sum(fp_w * cosb, axis=0),  # eq. (1) T
        "C_Ls": k * np.sum(fp_wr * s, axis=0),  # lift moment, sin psi side
        "C_Mc": k * np.sum(fp_wr * c, axis=0),  # lift moment, cos psi side
    }
    if Bl is not None:
        # h = d fp / d alpha, g = d fp / d u_P (with theta held), in the buffers t2 and x
        # (t1 scratch; y4 still holds 1 + (x/x_s)^4)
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
        GW = np.matmul(grid.WT, g)
        HW = np.matmul(grid.WT[:2], h)
        G0, G1, G2 = GW[:, 0], GW[:, 1], GW[:, 2]
        H0, H1 = HW[:, 0], HW[:, 1]
        # d beta_k / d lambda_j = Bl0j c + Bl1j s (=: db_j), its psi-derivative
        # Bl1j c - Bl0j s (=: ddb_j); with dA_j = inpl db_j - [j=0], dB_j = -ddb_j - e_j
        # (e = 0, c, s) and d theta_j = -KP db_j the load derivatives are
        #   dC_T,j  = k sum_psi [cosb (G0 dA_j + G1 dB_j + H0 dth_j) - sinb fp_w db_j]
        #   dC_Ls,j = k sum_psi s m_j,  dC_Mc,j = k sum_psi c m_j,  m_j = G1 dA_j + G2 dB_j + H1 dth_j
        # which, expanded in Bl, need only the azimuthal moments below (one matmul)
        sinb = np.sin(beta_k)
        P0 = cosb * (G0 * inpl - KP * H0) - fp_w * sinb  # last term: d cos(beta_k) / d beta_k
        Q0 = cosb * G1
        P1 = G1 * inpl - KP * H1
        Xs = np.stack([P0, Q0, P1, G2, G1, cosb * G0])  # (6, K, M)
        S = np.matmul(grid.WK, Xs)  # (6, 5, M): moments with c, s, c s, s^2, c^2
        (P0c, P0s), (Q0c, Q0s) = S[0, :2], S[1, :2]
        P1cs, P1ss, P1cc = S[2, 2], S[2, 3], S[2, 4]
        G2cs, G2ss, G2cc = S[3, 2], S[3, 3], S[3, 4]
        G1c, G1s = S[4, 0], S[4, 1]
        T0 = np.sum(Xs[5], axis=0)
        Bl0, Bl1 = Bl[:, 0, :].T, Bl[:, 1, :].T  # (3, M)
        dC = np.empty((3, 3, m))
        dC[0] = Bl0 * (P0c + Q0s) + Bl1 * (P0s - Q0c)
        dC[0, 0] -= T0
        dC[0, 1] -= Q0c
        dC[0, 2] -= Q0s
        dC[1] = Bl0 * (P1cs + G2ss) + Bl1 * (P1ss - G2cs)
        dC[1, 0] -= G1s
        dC[1, 1] -= G2cs
        dC[1, 2] -= G2ss
        dC[2] = Bl0 * (P1cc + G2cs) + Bl1 * (P1cs - G2cc)
        dC[2, 0] -= G1c
        dC[2, 1] -= G2cc
        dC[2, 2] -= G2cs
        dC = np.moveaxis(dC * k, -1, 0)  # (M, 3, 3)
        out["dC"] = dC
    if final:
        ft = t1
        np.multiply(cd, uT, out=ft)
        np.multiply(cl, uP, out=U2)  # U2 no longer needed
        ft -= U2
        ft *= U  # eq. (2): dF_t
        FTW = np.matmul(grid.WT[:2], ft)
        ft_w = FTW[:, 0]
        if Bl is None:
            sinb = np.sin(beta_k)
        out["C_H"] = k * np.sum(ft_w * s - fp_w * sinb * c, axis=0)  # eq. (1) H (aft +)
        out["C_S"] = k * np.sum(-ft_w * c - fp_w * sinb * s, axis=0)  # eq. (1) S (right +)
        out["C_Q"] = k * np.sum(FTW[:, 1] * cosb, axis=0)  # eq. (1) Q
    return out


def _newton_inflow(st, lam, C0, dC, lam_ref, n_iter, keep_going: bool = False):
    """n_iter Newton iterations of lambda = L_nl(lambda0) (C0 + dC (lambda - lam_ref)),
    all (M, 3) / (M, 3, 3) in and out; the Jacobian holds the exact d L_nl / d lambda0.

    A rotor whose Newton step is not finite (a singular Jacobian) comes back NaN, so it is
    never taken as converged; with ``keep_going`` (the starting guess) it keeps its last
    value instead."""
    geo = _wind_geometry(st["mu_x"], st["mu_y"])
    mz = st["mu_z"]
    x = np.ascontiguousarray(lam.T)  # (3, M)
    C0t, reft = C0.T, lam_ref.T
    D = np.ascontiguousarray(np.moveaxis(dC, 0, -1))  # (3, 3, M)
    LD = np.empty_like(D)
    for _ in range(n_iter):
        Cx = C0t + _matvec(D, x - reft)
        L, dL = _pitt_peters(geo, mz, x[0], derivative=True)
        R = x - _matvec(L, Cx)
        # J = I - L dC - (dL/d lambda0 Cx) e0^T
        for i in range(3):
            LD[i] = L[i, 0] * D[0] + L[i, 1] * D[1] + L[i, 2] * D[2]
        J = -LD
        J[0, 0] += 1.0
        J[1, 1] += 1.0
        J[2, 2] += 1.0
        J[:, 0] -= _matvec(dL, Cx)
        dx = _solve3(J, R)
        if keep_going:
            dx = np.where(np.isfinite(dx), dx, 0.0)
        x = x - np.clip(dx, -0.05, 0.05)
    return np.ascontiguousarray(x.T)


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


#: rotors per blade-element block: keeps the (block, K, radial) temporaries cache-sized
BET_BLOCK = 1024
#: passes with the exact load derivative: the first for every rotor, the next N_EXACT - 1
#: for the rotors whose last inflow step exceeded JACOBIAN_REFRESH_STEP (the others'
#: derivative is still good enough for the chord step to converge as fast); inner Newton
#: iterations of eq. (4) for the linear-aerodynamics start and on the first pass (one on
#: each later pass)
N_EXACT = 2
JACOBIAN_REFRESH_STEP = 3e-3
N_INIT = 2
N_FIRST = 2


def _blocked_pass(st, lam, beta, Bl, block, grid, final=True, fresh=None):
    """blade_element_pass over ``block``-sized slices of the rotors, outputs concatenated;
    with ``fresh`` (bool per rotor) only those rotors get the load derivative ``dC`` (the
    others' rows of it are NaN).

    Every rotor's numbers are computed by exactly the same operations whatever its block
    or position in it, so the result is bit-identical however a batch is split; a block
    of one rotor is padded to two (layout note)."""
    M = lam.shape[0]
    if Bl is not None and fresh is not None and not fresh.all():
        if not fresh.any():
            return _blocked_pass(st, lam, beta, None, block, grid, final)
        parts = []
        for idx, B in ((np.flatnonzero(fresh), Bl), (np.flatnonzero(~fresh), None)):
            parts.append((idx, _blocked_pass({k: v[idx] for k, v in st.items()}, lam[idx], beta[idx],
                                             None if B is None else B[idx], block, grid, final)))
        out = {k: np.empty(M) for k in parts[1][1]}
        for idx, part in parts:
            for k in out:
                out[k][idx] = part[k]
        out["dC"] = np.full((M, 3, 3), np.nan)
        out["dC"][parts[0][0]] = parts[0][1]["dC"]
        return out
    if M == 1:
        two = _blocked_pass({k: np.repeat(v, 2) for k, v in st.items()}, np.repeat(lam, 2, axis=0),
                            np.repeat(beta, 2, axis=0), None if Bl is None else np.repeat(Bl, 2, axis=0),
                            block, grid, final)
        return {k: v[:1] for k, v in two.items()}
    block = max(3, int(block))  # blocks of at least 3 split into parts of at least 2
    if M <= block:
        return blade_element_pass(st, lam, beta, final, grid, Bl=Bl)
    n_blocks = -(-M // block)
    edges = (np.arange(n_blocks + 1) * M) // n_blocks  # balanced: no block of one rotor
    parts = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sl = slice(lo, hi)
        parts.append(blade_element_pass({k: v[sl] for k, v in st.items()}, lam[sl], beta[sl], final, grid,
                                        Bl=None if Bl is None else Bl[sl]))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def solve_rotor(st, tol: float = P.INFLOW_TOL, max_iter: int = P.INFLOW_MAX_ITER,
                grid: RotorGrid = GRID, block: int | None = None, inflow_guess=None):
    """Solve inflow (eqs. 3-5) and flapping (eq. 9) to convergence for every rotor.

    Per-rotor iteration: flapping from the current inflow (affine, exact), a blade
    element pass for the loads and the exact derivative of C_T and the lift moments with
    respect to the inflow, then a Newton step of eq. (4).  Each rotor stops when the Newton
    step (largest change of [lambda0, lambda1c, lambda1s]) is below ``tol``; its loads are
    those of that last pass.  Rotors still moving after ``max_iter`` passes (or non-finite)
    come back with ``converged=False``.  Each pass runs over all rotors still moving, in
    blocks of ``block`` for the blade-element arrays, so the slow few of a large batch
    share their passes instead of paying the per-pass overhead once per chunk.

    ``inflow_guess`` ``(M, 3)``: a starting inflow [lambda0, lambda1c, lambda1s] per rotor
    (e.g. the last step's solution in a simulation) instead of the linear-aerodynamics
    start; rows that are not finite, or with |lambda0| >= 1, get that start. The converged result is the same to
    the tolerance; the iteration only starts closer (fewer passes).
    """
    block = BET_BLOCK if block is None else int(block)
    M = st["theta0"].shape[0]
    if M < 2:
        raise ValueError("solve_rotor needs at least two rotors (the layout note)")
    beta_base, Bl, c0, Cl, Pi = flapping_coefficients(st["mu_x"], st["mu_y"], st["mu_z"], st["p_bar"],
                                                      st["q_bar"], st["r_bar"], st["theta0"],
                                                      st["theta1c"], st["theta1s"], grid,
                                                      nu2_minus_1=st.get("nu2_minus_1"), return_pi=True)
    # starting inflow: the same quasi-steady Pitt-Peters equations solved with the
    # linear-aerodynamics loads (affine in lambda), a few O(M) Newton iterations
    guess = None if inflow_guess is None else np.asarray(inflow_guess, dtype=float)
    if guess is not None and guess.shape != (M, 3):
        raise ValueError(f"inflow_guess must be ({M}, 3), got {guess.shape}")
    good = None if guess is None else np.all(np.isfinite(guess), axis=1) & (np.abs(guess[:, 0]) < 1.0)
    if good is not None and good.all():
        lam = guess.copy()
    else:
        lam = np.zeros((M, 3))
        lam[:, 0] = _initial_lambda0(st)
        lam = _newton_inflow(st, lam, c0, Cl, np.zeros((M, 3)), N_INIT, keep_going=True)
        if good is not None:
            lam[good] = guess[good]
    converged = np.zeros(M, dtype=bool)
    iters = np.zeros(M, dtype=int)
    out = {k: np.full(M, np.nan) for k in ("C_T", "C_Ls", "C_Mc", "C_H", "C_S", "C_Q")}
    lam_out = np.full((M, 3), np.nan)
    beta_out = np.full((M, 2), np.nan)
    beta_free = np.full((M, 2), np.nan)
    dC_store = np.zeros((M, 3, 3))
    last_step = np.full(M, np.inf)
    active = np.arange(M)
    for it in range(max_iter):
        if active.size == 0:
            break
        padded = active.size == 1
        if padded:  # never a pass of one rotor (layout note): run it twice
            active = np.repeat(active, 2)
        # rows of the rotors still moving (all of them, as a plain slice, on the first passes)
        everyone = active.size == M and not padded
        rows = slice(None) if everyone else active
        sub = st if everyone else {k: v[rows] for k, v in st.items()}
        la = lam[rows]
        Bs = Bl[rows]
        beta_f = beta_base[rows] + np.einsum("mij,mj->mi", Bs, la)
        # the flapping stop: a disc past it sits on it, and the inflow Newton step sees
        # the derivative of the limited flap
        beta, at_stop, Bs = flap_stop(beta_f, Bs)
        # the exact load derivative on the first pass, and on the next N_EXACT - 1 passes
        # for the rotors whose last step was larger than JACOBIAN_REFRESH_STEP; the others
        # go on with the derivative they have (a chord step: converging as fast for those)
        fresh = (last_step[rows] > JACOBIAN_REFRESH_STEP) if it < N_EXACT else np.zeros(active.size, bool)
        any_fresh = fresh.any()  # (last_step starts at inf: everyone on the first pass)
        # the first pass is never taken as the last (it starts from a guess: linear aero or
        # the caller's inflow_guess),
        # so it skips the in-plane and torque loads, which are only kept from the last pass
        final = it > 0
        bet = _blocked_pass(sub, la, beta, Bs if any_fresh else None, block, grid, final, fresh)
        for k in out:
            if k in bet:
                out[k][rows] = bet[k]
        lam_out[rows] = la
        beta_out[rows] = beta
        beta_free[rows] = beta_f
        Ck = np.stack([bet["C_T"], bet["C_Ls"], bet["C_Mc"]], axis=1)
        if any_fresh:
            dC_store[active[fresh]] = bet["dC"][fresh]
        # Newton step of the blade-element pass: solve lambda = L_nl(lambda0) C(lambda) with
        # C linearised about this pass (exact derivative dC), the nonlinearity of L_nl in
        # lambda0 (V_T, V, wake angle) kept in the inner Newton iterations (O(M) each)
        x = _newton_inflow(sub, la, Ck, dC_store[rows], la, N_FIRST if it == 0 else 1)
        step = x - la
        change = np.max(np.abs(step), axis=1)
        finite = np.isfinite(change) & (np.abs(x[:, 0]) < 1.0) & np.isfinite(bet["C_T"])
        lam[rows] = np.where(finite[:, None], x, la)
        last_step[rows] = change
        iters[rows] = it + 1
        done = finite & (change < tol) & final
        converged[active[done]] = True
        active = active[finite & ~done]
        if padded:
            active = active[:1]
    out["lambda"] = lam_out
    out["beta"] = beta_out
    out["beta_free"] = beta_free
    # the stop's moment (per I_beta Omega^2, eq. 9 units): what the free solution's
    # imbalance Pi (beta_free - beta) would be; zero off the stop
    excess = beta_free - beta_out
    out["at_stop"] = np.any(np.abs(excess) > 0, axis=1)
    out["stop_moment"] = np.einsum("mij,mj->mi", Pi, np.where(out["at_stop"][:, None], excess, 0.0))
    out["converged"] = converged
    out["iterations"] = iters
    return out
