"""Design and modal constants of the absorber: ω1, the tuned stiffness k, c for a damping ratio,
the slow-flow coupling coefficients (P, Q), static offsets and the linearised frequencies (SI unless
said nondimensional)."""
from __future__ import annotations

import math

import numpy as np

from plant.absorber.params import AbsorberParams, _check_model
from plant.errors import PlantInputError


# ------------------------------------------------------------------------------------------------
# modal constants and design
# ------------------------------------------------------------------------------------------------
def omega1_rad_s(p: AbsorberParams, km_n_per_m: float | None = None) -> float:
    """Torsional natural frequency ω1 = sqrt(km D/(Ip Ig*)) (Eq. 50, Rp^2 in place of the typo), rad/s."""
    km = p.k0_n_per_m if km_n_per_m is None else km_n_per_m
    return math.sqrt(km / p.me_kg)


def tuned_k_n_per_m(p: AbsorberParams) -> float:
    """Absorber stiffness tuned to 1:1 internal resonance, k = m ω1^2 (Eq. 51), N/m."""
    return p.m_kg * omega1_rad_s(p) ** 2


def c_for_xi2(p: AbsorberParams, xi2: float) -> float:
    """Absorber damping c = 2 m ω2 ξ2 (ω2 = sqrt(k/m)), N s/m."""
    return 2.0 * p.m_kg * math.sqrt(p.k_n_per_m / p.m_kg) * xi2


def modal_constants(p: AbsorberParams, model: str = "paper") -> dict:
    """Modal and slow-flow constants (docs/absorber.rst).

    SI: ``omega1_rad_s``, ``omega2_rad_s``, ``k_tuned_n_per_m``, ``c_n_s_per_m`` (c for ξ2 = 0.007 is
    ``c_xi2_0p007_n_s_per_m``), ``kappa_phys_rad_s``, ``omega_g_rad_s``. Nondimensional: ``xi1``
    (from cm), ``xi2`` (from c), ``mbar``, ``mu`` = Ω/ω1, ``mu_hat`` = μ/ε, ``P``, ``Q``, ``kappa``,
    ``v`` (at σ = 0, ω̂2 = 1). ``model`` selects Q = μ̂/(Mbar ω̂2) (paper) or μ̂/ω̂2 (eq2).
    """
    _check_model(model)
    w1 = omega1_rad_s(p)
    w2 = math.sqrt(p.k_n_per_m / p.m_kg)
    mu = p.omega_g_rad_s / w1
    P, Q = slowflow_pq(p, model, 0.0)
    kappa = math.sqrt(P * Q)
    return {
        "model": model,
        "omega1_rad_s": w1,
        "omega1_k0_6p67e7_rad_s": omega1_rad_s(p, 6.67e7),
        "omega2_rad_s": w2,
        "omega_clamped_pinion_rad_s": math.sqrt(p.k0_n_per_m * p.rg_m ** 2 / p.ig_star_kg_m2),
        "k_tuned_n_per_m": tuned_k_n_per_m(p),
        "k_n_per_m": p.k_n_per_m,
        "c_n_s_per_m": p.c_n_s_per_m,
        "c_xi2_0p007_n_s_per_m": 2.0 * p.m_kg * w2 * 0.007,
        "xi1": p.cm_n_s_per_m / (2.0 * w1 * p.me_kg),
        "xi1_slow": p.xi1_slow,
        "xi2": p.c_n_s_per_m / (2.0 * p.m_kg * w2),
        "ig_star_kg_m2": p.ig_star_kg_m2,
        "me_kg": p.me_kg,
        "mbar": p.mbar,
        "omega_g_rad_s": p.omega_g_rad_s,
        "mu": mu,
        "mu_hat": mu / p.epsilon,
        "epsilon": p.epsilon,
        "P": P,
        "Q": Q,
        "kappa": kappa,
        "kappa_phys_rad_s": p.epsilon * w1 * kappa,
        "v": P / Q,
        "detuning_rad_s": w2 - w1,
        "rp_m": p.rp_m,
        "rg_m": p.rg_m,
        "tp_balanced_n_m": p.tp_balanced_n_m,
    }


def static_offsets(p: AbsorberParams, omega_g_rad_s: float | None = None) -> tuple[float, float]:
    """Static values at steady gear speed Ω: (x_s, delta_s) in m.

    x_s = m r Ω^2/(k − m Ω^2) (centrifugal offset), delta_s = Tg/(Rg k0) + e0 (mesh deflection)."""
    w = p.omega_g_rad_s if omega_g_rad_s is None else omega_g_rad_s
    den = p.k_n_per_m - p.m_kg * w ** 2
    if den <= 0.0:
        raise PlantInputError("absorber spring too soft: k <= m Ω^2 (no static offset)")
    return p.m_kg * p.r_m * w ** 2 / den, p.tg_n_m / (p.rg_m * p.k0_n_per_m) + p.e0_m


def linear_frequencies(p: AbsorberParams, locked: bool = False) -> np.ndarray:
    """Undamped linearised frequencies (rad/s) of Eq. (2) about steady rotation, km = k0.

    Locked: [ω1]. Free: the split pair about ω1, roots of
    ω^4 − (a + g + b e) ω^2 + a g = 0, with a = k0 (Rp^2/Ip + Rg^2/J), J = Ig + m (r + x_s)^2,
    g = (k − mΩ^2)/m + 4 m (r+x_s)^2 Ω^2/Jt, Jt = J + Ip Rg^2/Rp^2, b = 2 m (r+x_s) Ω Rg/J,
    e = 2 (r+x_s) Ω Rg Ip/(Rp^2 Jt) (the rigid mode eliminated through L = const).
    """
    if locked:
        return np.array([omega1_rad_s(p)])
    xs, _ = static_offsets(p)
    rs = p.r_m + xs
    w = p.omega_g_rad_s
    J = p.ig_kg_m2 + p.m_kg * rs ** 2
    Jt = J + p.ip_kg_m2 * p.rg_m ** 2 / p.rp_m ** 2
    a = p.k0_n_per_m * (p.rp_m ** 2 / p.ip_kg_m2 + p.rg_m ** 2 / J)
    g = (p.k_n_per_m - p.m_kg * w ** 2) / p.m_kg + 4.0 * p.m_kg * rs ** 2 * w ** 2 / Jt
    be = (2.0 * p.m_kg * rs * w * p.rg_m / J) * (2.0 * rs * w * p.rg_m * p.ip_kg_m2 / (p.rp_m ** 2 * Jt))
    s = a + g + be
    disc = math.sqrt(s * s - 4.0 * a * g)
    return np.sqrt(np.array([(s - disc) / 2.0, (s + disc) / 2.0]))


def slowflow_pq(p: AbsorberParams, model: str = "paper", sigma: float = 0.0) -> tuple[float, float]:
    """Coupling coefficients (P, Q) of the solvability conditions, with ω̂2 = 1 + ε σ and μ̂ = μ/ε:
    P = (m r^2/Ig*) Mbar μ̂ ω̂2, Q = μ̂/(Mbar ω̂2) (paper) or μ̂/ω̂2 (eq2)."""
    _check_model(model)
    mu_hat = p.omega_g_rad_s / omega1_rad_s(p) / p.epsilon
    w2 = 1.0 + p.epsilon * sigma
    ratio = p.m_kg * p.r_m ** 2 / p.ig_star_kg_m2
    P = ratio * p.mbar * mu_hat * w2
    Q = mu_hat / (p.mbar * w2) if model == "paper" else mu_hat / w2
    return P, Q
