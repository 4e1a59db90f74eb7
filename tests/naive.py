"""Slow reference implementations kept for tests and benchmarks (the code they were replaced by is
checked against them): the root-based bisection of the phasor bound and the dense-eigenvalue
bisection of the narrowband loop's mu_max."""
from __future__ import annotations

import math

import numpy as np

from controllers.fxlms import phasor_root_radius


def phasor_a_max_bisect(delay: int, phase_error_rad: float = 0.0) -> float:
    """The former ``controllers.fxlms.phasor_a_max``: 80 bisection steps on the largest root radius of
    z^{D+1} - z^D + a e^{j phi} (0 for |phi| >= 90 deg)."""
    D = int(delay)
    phi = float(phase_error_rad)
    if abs(phi) >= np.pi / 2:
        return 0.0
    if phi == 0.0:
        return 2.0 * math.sin(math.pi / (2.0 * (2 * D + 1)))
    lo, hi = 0.0, 2.0 * math.sin(math.pi / (2.0 * (2 * D + 1))) * 1.0001 + 1e-12
    hi = max(hi, 2.0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if phasor_root_radius(D, mid, phi) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


def spectral_radius(A) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def exact_mu_max_dense(lp, omegas_rad, shat_gains, delay_samples: int = 1, mu_guess: float = 1.0) -> float:
    """The former ``avc.closedloop.exact_mu_max_narrowband`` (on the engine's loop arrays): bisection (to 0.1 %, from below) on the
    spectral radius of the dense ``narrowband_loop_matrix``; 0 if no mu > 0 is stable."""
    from avc.engine.paths import notch_loop_matrix as narrowband_loop_matrix

    def stable(mu):
        return spectral_radius(narrowband_loop_matrix(lp, omegas_rad, shat_gains, mu, delay_samples)) < 1.0 - 1e-12

    lo, hi = 0.0, float(mu_guess)
    while stable(hi):
        lo, hi = hi, hi * 4.0
        if hi > 1e30:
            return math.inf
    if lo == 0.0:
        tiny = hi
        for _ in range(60):
            tiny *= 0.25
            if stable(tiny):
                lo = tiny
                break
        else:
            return 0.0
        hi = lo * 4.0
    while hi / lo > 1.001:
        mid = math.sqrt(lo * hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo
