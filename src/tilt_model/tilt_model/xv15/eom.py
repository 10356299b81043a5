"""Section 2.1.3: the 6-DoF Euler-angle equations of motion, eq. (13).

    X = m (u' + q w - r v) + m g sin(theta)
    Y = m (v' + r u - p w) - m g cos(theta) sin(phi)
    Z = m (w' + p v - q u) - m g cos(theta) cos(phi)
    L = p' Ix - Ixz (p q + r') + q r (Iz - Iy)
    M = q' Iy + r p (Ix - Iz) + (p^2 - r^2) Ixz
    N = r' Iz - Ixz (p' - q r) + p q (Iy - Ix)
    phi'   = p + tan(theta) (q sin(phi) + r cos(phi))
    theta' = q cos(phi) - r sin(phi)
    psi'   = sec(theta) (q sin(phi) + r cos(phi))

NOTE: the paper prints the pitch equation as "q' Iy - r p (Ix - Iz) + ..."; the sign of
the r p term there is a misprint (Euler's equation gives + r p (Ix - Iz)), the correct
form is used.
"""
from __future__ import annotations

import numpy as np

from . import params as P


def inertia(nacelle_rad):
    """Ix, Iy, Iz, Ixz (kg m^2) at the nacelle angle (TM X-62407, linear in nacelle)."""
    f = nacelle_rad / (0.5 * np.pi)
    Ix = P.IXX_HELI_KGM2 + f * (P.IXX_AIRP_KGM2 - P.IXX_HELI_KGM2)
    Iy = P.IYY_HELI_KGM2 + f * (P.IYY_AIRP_KGM2 - P.IYY_HELI_KGM2)
    Iz = P.IZZ_HELI_KGM2 + f * (P.IZZ_AIRP_KGM2 - P.IZZ_HELI_KGM2)
    return Ix, Iy, Iz, np.full_like(f, P.IXZ_KGM2)


def state_derivative(states, F, Mo, nacelle_rad):
    """x-dot (N, 9) in the order [p, q, r, phi, theta, psi, u, v, w] from eq. (13)."""
    p, q, r, phi, theta, psi, u, v, w = states.T
    m, g = P.MASS_KG, P.G_MPS2
    Ix, Iy, Iz, Ixz = inertia(nacelle_rad)
    sphi, cphi = np.sin(phi), np.cos(phi)
    sth, cth = np.sin(theta), np.cos(theta)
    u_dot = F[:, 0] / m - q * w + r * v - g * sth
    v_dot = F[:, 1] / m - r * u + p * w + g * cth * sphi
    w_dot = F[:, 2] / m - p * v + q * u + g * cth * cphi
    a = Mo[:, 0] + Ixz * p * q - q * r * (Iz - Iy)
    b = Mo[:, 2] - Ixz * q * r - p * q * (Iy - Ix)
    det = Ix * Iz - Ixz * Ixz
    p_dot = (Iz * a + Ixz * b) / det
    r_dot = (Ixz * a + Ix * b) / det
    q_dot = (Mo[:, 1] - r * p * (Ix - Iz) - (p * p - r * r) * Ixz) / Iy
    qs_rc = q * sphi + r * cphi
    phi_dot = p + np.tan(theta) * qs_rc
    theta_dot = q * cphi - r * sphi
    psi_dot = qs_rc / cth
    return np.stack([p_dot, q_dot, r_dot, phi_dot, theta_dot, psi_dot, u_dot, v_dot, w_dot], axis=1)
