"""Element matrices of the geared-rotor FE model (Guan et al. 2004, Eqs. 1-4, 9).

Each function returns SI matrices; the local coordinate order is given in its docstring.
"""
from __future__ import annotations

import numpy as np


def beam_matrices(length_m: float, radius_m: float, youngs_pa: float, shear_pa: float,
                  density_kg_m3: float) -> tuple[np.ndarray, np.ndarray]:
    """Euler-Bernoulli bending + St-Venant torsion beam, Eqs. (1)-(2) of the paper.

    Local DOFs (u_z1, theta_x1, theta_y1, u_z2, theta_x2, theta_y2) with theta_x = du_z/dy.
    K1 = EI/L^3, Ks = GJ/L, m = rho A L, A = pi R^2, I = pi R^4/4, J = pi R^4/2.
    Consistent mass for bending (m/420 [156 22L 54 -13L; ...]) and torsion (m R^2/6, m R^2/12).
    Returns (K [N/m, N, N m/rad], M [kg, kg m, kg m^2]).
    """
    L, R = float(length_m), float(radius_m)
    area = np.pi * R ** 2
    inertia = np.pi * R ** 4 / 4.0
    polar = np.pi * R ** 4 / 2.0
    k1 = youngs_pa * inertia / L ** 3
    ks = shear_pa * polar / L
    m = density_kg_m3 * area * L
    K = np.array([
        [12 * k1, 6 * k1 * L, 0, -12 * k1, 6 * k1 * L, 0],
        [6 * k1 * L, 4 * k1 * L ** 2, 0, -6 * k1 * L, 2 * k1 * L ** 2, 0],
        [0, 0, ks, 0, 0, -ks],
        [-12 * k1, -6 * k1 * L, 0, 12 * k1, -6 * k1 * L, 0],
        [6 * k1 * L, 2 * k1 * L ** 2, 0, -6 * k1 * L, 4 * k1 * L ** 2, 0],
        [0, 0, -ks, 0, 0, ks],
    ], dtype=float)
    M = (m / 420.0) * np.array([
        [156, 22 * L, 0, 54, -13 * L, 0],
        [22 * L, 4 * L ** 2, 0, 13 * L, -3 * L ** 2, 0],
        [0, 0, 70 * R ** 2, 0, 0, 35 * R ** 2],
        [54, 13 * L, 0, 156, -22 * L, 0],
        [-13 * L, -3 * L ** 2, 0, -22 * L, 4 * L ** 2, 0],
        [0, 0, 35 * R ** 2, 0, 0, 70 * R ** 2],
    ], dtype=float)
    return K, M


def mesh_vector(gear_base_radius_m: float, pinion_base_radius_m: float) -> np.ndarray:
    """Mesh kinematic vector c on (u_zg, theta_xg, theta_yg, u_zp, theta_xp, theta_yp).

    Dynamic mesh force F_mesh = K_m (c.x - e) (Eq. 10); c = [1, 0, -R_g, -1, 0, -R_p].
    """
    return np.array([1.0, 0.0, -gear_base_radius_m, -1.0, 0.0, -pinion_base_radius_m])


def mesh_stiffness(mesh_k_n_per_m: float, gear_base_radius_m: float, pinion_base_radius_m: float) -> np.ndarray:
    """K_mesh = K_m c c^T (equals Eq. 3 entry by entry)."""
    c = mesh_vector(gear_base_radius_m, pinion_base_radius_m)
    return mesh_k_n_per_m * np.outer(c, c)


def mesh_te_force(mesh_k_n_per_m: float, gear_base_radius_m: float, pinion_base_radius_m: float,
                  te_m: float = 1.0) -> np.ndarray:
    """Generalised TE force F = K_m e c (Eq. 9), on the same 6 local DOFs; N and N m per metre of TE."""
    return mesh_k_n_per_m * te_m * mesh_vector(gear_base_radius_m, pinion_base_radius_m)


def paper_eq3(Km: float, Rg: float, Rp: float) -> np.ndarray:
    """Eq. (3) exactly as printed in the paper (for the sign-consistency check)."""
    return np.array([
        [Km, 0, -Km * Rg, -Km, 0, -Km * Rp],
        [0, 0, 0, 0, 0, 0],
        [-Km * Rg, 0, Km * Rg ** 2, Km * Rg, 0, Km * Rg * Rp],
        [-Km, 0, Km * Rg, Km, 0, Km * Rp],
        [0, 0, 0, 0, 0, 0],
        [-Km * Rp, 0, Km * Rp * Rg, Km * Rp, 0, Km * Rp ** 2],
    ], dtype=float)


def paper_eq9(Km: float, Rg: float, Rp: float) -> np.ndarray:
    """Eq. (9) as printed, on (u_zg, theta_xg, theta_yg, u_zp, theta_xp, theta_yp), per metre of TE."""
    return np.array([Km, 0.0, -Km * Rg, -Km, 0.0, -Km * Rp])


def spring2(k: float) -> np.ndarray:
    """Two-node spring k [[1, -1], [-1, 1]]."""
    return k * np.array([[1.0, -1.0], [-1.0, 1.0]])
