"""Slow flow of the absorber (multiple scales, docs/absorber.rst): closed form and numerical
trajectories, Δa1, bandwidth, decay rate and optimal ξ2. All nondimensional, slow time T1 = ε ω1 t."""
from __future__ import annotations

import math

import numpy as np

from plant.absorber.design import slowflow_pq
from plant.absorber.params import AbsorberParams
from plant.errors import PlantInputError


# ------------------------------------------------------------------------------------------------
# slow flow (multiple scales, docs/absorber.rst); all nondimensional, slow time T1 = ε ω1 t
# ------------------------------------------------------------------------------------------------
def slowflow_matrix(p: AbsorberParams, sigma: float, xi1: float, xi2: float, model: str = "paper") -> np.ndarray:
    """Constant matrix of the linear slow flow for (A1, A2 e^{jσT1}):
    d/dT1 [u, w] = [[−ξ1, −P], [Q, −ξ2 ω̂2 + jσ]] [u, w]."""
    P, Q = slowflow_pq(p, model, sigma)
    w2 = 1.0 + p.epsilon * sigma
    return np.array([[-xi1, -P], [Q, -xi2 * w2 + 1j * sigma]], dtype=complex)


def slowflow_closed(p: AbsorberParams, T1, sigma: float = 0.0, xi1: float = 0.0, xi2: float = 0.0,
                    a10: float | None = None, model: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """Closed-form slow flow (matrix exponential by eigen-decomposition) from a1 = a10, a2 = 0.
    Returns (a1, a2) at slow times T1 (nondimensional amplitudes; a2 is in units of r)."""
    a10 = p.a10 if a10 is None else a10
    A = slowflow_matrix(p, sigma, xi1, xi2, model)
    lam, V = np.linalg.eig(A)
    c = np.linalg.solve(V, np.array([a10 / 2.0, 0.0], dtype=complex))
    T1 = np.atleast_1d(np.asarray(T1, dtype=float))
    z = (V[None, :, :] * (c[None, None, :] * np.exp(lam[None, None, :] * T1[:, None, None]))).sum(axis=2)
    return 2.0 * np.abs(z[:, 0]), 2.0 * np.abs(z[:, 1])


def slowflow_integrate(p: AbsorberParams, T1_end: float, sigma: float = 0.0, xi1: float = 0.0,
                       xi2: float = 0.0, a10: float | None = None, model: str = "paper",
                       n_out: int = 4001, form: str = "complex", rtol: float = 1e-10):
    """Numerical slow flow (scipy DOP853). ``form='complex'``: the linear complex equations for
    (A1, A2); ``form='polar'``: Eqs. (41), (42), (46) from a2(0) = 1e-9 a10, ψ(0) = π/2 (the polar
    form is singular at a2 = 0). Returns (T1, a1, a2)."""
    from scipy.integrate import solve_ivp

    a10 = p.a10 if a10 is None else a10
    P, Q = slowflow_pq(p, model, sigma)
    w2 = 1.0 + p.epsilon * sigma
    T = np.linspace(0.0, T1_end, n_out)
    if form == "complex":
        A = slowflow_matrix(p, sigma, xi1, xi2, model)

        def f(_t, z):
            u = z[0] + 1j * z[1]
            w = z[2] + 1j * z[3]
            du = A[0, 0] * u + A[0, 1] * w
            dw = A[1, 0] * u + A[1, 1] * w
            return [du.real, du.imag, dw.real, dw.imag]

        sol = solve_ivp(f, (0.0, T1_end), [a10 / 2, 0.0, 0.0, 0.0], method="DOP853", t_eval=T,
                        rtol=rtol, atol=1e-14 * a10)
        return T, 2 * np.hypot(sol.y[0], sol.y[1]), 2 * np.hypot(sol.y[2], sol.y[3])
    if form != "polar":
        raise PlantInputError(f"unknown form {form!r}")

    def g(_t, s):
        a1, a2, psi = s
        return [-xi1 * a1 - P * a2 * math.cos(psi),
                -xi2 * w2 * a2 + Q * a1 * math.cos(psi),
                sigma - (Q * a1 / a2) * math.sin(psi) + (P * a2 / a1) * math.sin(psi)]

    sol = solve_ivp(g, (0.0, T1_end), [a10, 1e-9 * a10, math.pi / 2], method="DOP853", t_eval=T,
                    rtol=rtol, atol=1e-16 * a10)
    return T, sol.y[0], sol.y[1]


def delta_a1_closed(p: AbsorberParams, sigma, model: str = "paper", a10: float | None = None) -> np.ndarray:
    """Undamped maximum drop of a1, Δa1 = a10 [1 − |σ|/sqrt(σ^2 + 4κ^2)] (κ^2 = P Q, independent of σ)."""
    a10 = p.a10 if a10 is None else a10
    s = np.asarray(sigma, dtype=float)
    P, Q = slowflow_pq(p, model, 0.0)
    return a10 * (1.0 - np.abs(s) / np.sqrt(s ** 2 + 4.0 * P * Q))


def delta_a1_numeric(p: AbsorberParams, sigma, model: str = "paper", T1_end: float = 2000.0,
                     n_out: int = 20001, a10: float | None = None) -> np.ndarray:
    """Δa1 = a10 − min a1 over 0 ≤ T1 ≤ T1_end, undamped, by the closed-form trajectory sampled on
    ``n_out`` points (the measurement of Table 3 / Fig. 7)."""
    a10 = p.a10 if a10 is None else a10
    T = np.linspace(0.0, T1_end, n_out)
    out = []
    for s in np.atleast_1d(np.asarray(sigma, dtype=float)):
        a1, _ = slowflow_closed(p, T, float(s), 0.0, 0.0, a10, model)
        out.append(a10 - a1.min())
    return np.array(out)


def bandwidth(p: AbsorberParams, model: str = "paper") -> dict:
    """Half-power band of Δa1(σ) (closed form), both criteria: Δa1 = max/2 gives σ = ±2κ/sqrt(3);
    Δa1 = max/√2 gives σ = ±2κ sqrt(q/(1−q)), q = (1 − 1/√2)^2. Nondimensional σ."""
    P, Q = slowflow_pq(p, model, 0.0)
    kappa = math.sqrt(P * Q)
    s_half = 2.0 * kappa / math.sqrt(3.0)
    q = (1.0 - 1.0 / math.sqrt(2.0)) ** 2
    s_rt2 = 2.0 * kappa * math.sqrt(q / (1.0 - q))
    return {"kappa": kappa,
            "half_max": {"sigma1": -s_half, "sigma2": s_half, "width": 2 * s_half},
            "max_over_sqrt2": {"sigma1": -s_rt2, "sigma2": s_rt2, "width": 2 * s_rt2}}


def bandwidth_from_samples(sigma, delta_a1) -> dict:
    """Half-power edges from sampled Δa1(σ) by linear interpolation either side of the peak (both
    criteria); None where the curve does not fall below the level inside the sampled range."""
    s = np.asarray(sigma, dtype=float)
    d = np.asarray(delta_a1, dtype=float)
    i0 = int(np.argmax(d))
    out = {}
    for name, lev in (("half_max", d[i0] / 2.0), ("max_over_sqrt2", d[i0] / math.sqrt(2.0))):
        lo = hi = None
        for i in range(i0, 0, -1):
            if d[i - 1] <= lev <= d[i]:
                lo = s[i - 1] + (lev - d[i - 1]) * (s[i] - s[i - 1]) / (d[i] - d[i - 1])
                break
        for i in range(i0, len(s) - 1):
            if d[i + 1] <= lev <= d[i]:
                hi = s[i] + (d[i] - lev) * (s[i + 1] - s[i]) / (d[i] - d[i + 1])
                break
        out[name] = {"sigma1": lo, "sigma2": hi,
                     "width": (hi - lo) if (lo is not None and hi is not None) else None}
    return out


def decay_rate(p: AbsorberParams, xi2, model: str = "paper", sigma: float = 0.0,
               reading: str = "printed") -> np.ndarray:
    """Slow-time decay rate −max Re λ of the damped slow flow (per unit T1) for absorber ratios ξ2.

    reading ``printed`` (assumption 8 i): ξ1 = xi1_slow and ξ2 plugged in as printed;
    ``scaled`` (ii): ξ̂ = ξ/ε for both ξ1 and ξ2 (physical damping ratios). Multiply by ε ω1 for 1/s.
    """
    if reading not in ("printed", "scaled"):
        raise PlantInputError(f"unknown reading {reading!r}")
    f = 1.0 if reading == "printed" else 1.0 / p.epsilon
    out = []
    for x2 in np.atleast_1d(np.asarray(xi2, dtype=float)):
        lam = np.linalg.eigvals(slowflow_matrix(p, sigma, p.xi1_slow * f, x2 * f, model))
        out.append(-float(np.max(lam.real)))
    return np.array(out)


def optimal_xi2(p: AbsorberParams, model: str = "paper", reading: str = "printed") -> dict:
    """ξ2 of fastest decay at σ = 0: closed form ξ2 = ξ1 + 2κ (in the slow-flow scaling; divided back
    by 1/ε for the ``scaled`` reading) and a numerical maximisation of ``decay_rate``."""
    from scipy.optimize import minimize_scalar

    P, Q = slowflow_pq(p, model, 0.0)
    kappa = math.sqrt(P * Q)
    f = 1.0 if reading == "printed" else 1.0 / p.epsilon
    closed = (p.xi1_slow * f + 2.0 * kappa) / f
    res = minimize_scalar(lambda z: -decay_rate(p, z, model, 0.0, reading)[0],
                          bounds=(0.0, 4.0 * closed), method="bounded", options={"xatol": 1e-10 * closed})
    return {"xi2_closed": closed, "xi2_numeric": float(res.x), "rate_max": float(-res.fun),
            "rate_units": "per unit slow time T1 (x eps*omega1 for 1/s)", "reading": reading}
