"""Noise at a controlled line: the converged narrowband loop driven by white noise, exactly.

:func:`line_noise_power` gives the expected single-bin DFT power of the physical error at a line when
unit-variance white noise enters at the error sensor or at the actuator command of the converged
narrowband loop (the exact LTI notch-filter model, :func:`avc.engine.paths.notch_loop_matrix`).
With the loop matrix A = V diag(lambda) V^{-1}, the stationary covariance, the autocovariance
R(m) = c A^m P c and the windowed sum over m are all closed forms in the eigenvalues: one eigen-
decomposition instead of a Lyapunov solve and N matrix-vector products.
"""
from __future__ import annotations

import numpy as np

from avc.engine.paths import notch_loop_matrix, notch_output_rows
from avc.errors import InputError, StabilityError


def _weighted_geometric(q: np.ndarray, N: int) -> np.ndarray:
    """G(q) = sum_{m=1}^{N-1} (N - m) q^m, elementwise (complex q, |q| < 1), in closed form:
    q [(N - 1) - N q + q^N] / (1 - q)^2."""
    return q * ((N - 1) - N * q + q ** N) / (1.0 - q) ** 2


def line_noise_power(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int, n_window: int,
                     inject: str = "sensor", harmonic_index: int = 0, k: int = 0, j: int = 0) -> float:
    """Expected E|X_h|^2, X_h = (2/N) sum_n y(n) e^{-j w_h n} over N = ``n_window`` samples, of the
    physical error y (sensor k) when unit-variance white noise drives the converged narrowband loop of
    actuator j on sensor k:

    * ``inject="sensor"``: the noise is m2 at the error sensor: y = -T m2 with T = 1 - sensitivity,
      T(w_h) = 1, so a wide notch gives the white floor 4 sigma^2/N and a notch narrower than the bin less;
    * ``inject="command"``: the noise adds to the actuator command (reference noise fed through the
      converged weights, variance |w|^2 sigma_1^2 per unit here); it reaches y through S and is then
      suppressed by the loop's own sensitivity at the line.

    Exact for the sensor case (the loop is LTI); for the command case the noise terms of the weight
    update are neglected (second order in the noise). E|X|^2 = (4/N^2) [N R(0) + 2 sum_{m=1}^{N-1}
    (N - m) R(m) cos(w_h m)] with R the output autocovariance. Units: (error unit)^2 per unit noise
    variance.
    """
    return line_noise_powers(arrays, omegas_rad, shat_gains, mu, delay_samples, [n_window], inject,
                             harmonic_index, k, j)[0]


def line_noise_powers(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int, windows,
                      inject: str = "sensor", harmonic_index: int = 0, k: int = 0, j: int = 0,
                      modes=None) -> list:
    """:func:`line_noise_power` for several window lengths from one eigen-decomposition. ``modes``: what
    :func:`noise_modes` returned for these arguments (computed here if not given)."""
    if inject not in ("sensor", "command"):
        raise InputError(f"inject must be 'sensor' or 'command', got {inject!r}", parameter="inject")
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    lam, alpha = noise_modes(arrays, om, shat_gains, mu, delay_samples, inject, k, j) if modes is None else modes
    if np.max(np.abs(lam)) >= 1.0:
        raise StabilityError(f"mu={mu:.4g}: the loop is unstable, no steady noise level")
    w0 = float(om[harmonic_index])
    e = np.exp(1j * w0)
    r0 = float(np.sum(alpha).real)
    out = []
    for N in windows:
        N = int(N)
        s = np.sum(alpha * (_weighted_geometric(lam * e, N) + _weighted_geometric(lam / e, N))).real  # 2 sum cos
        out.append(4.0 * (N * r0 + s) / (N * N))
    return out


def noise_modes(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int, inject: str = "sensor",
                k: int = 0, j: int = 0):
    """(lambda, alpha): the eigenvalues of the notch loop matrix and the weights with which they make
    the output autocovariance, R(m) = Re sum_i alpha_i lambda_i^m, for unit white noise at ``inject``:
    the costly part of :func:`line_noise_powers` (one dense eigen-decomposition), the same for every
    line and window of a run."""
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    A = notch_loop_matrix(arrays, om, shat_gains, mu, delay_samples, k, j)
    from plant._blas import limited

    with limited(1):    # small dense LAPACK: one thread, so the figure never depends on it
        lam, V = np.linalg.eig(A)
        cy, bs, bc = notch_output_rows(arrays, len(om), delay_samples, k, j)
        beta = np.linalg.solve(V, bs if inject == "sensor" else bc)   # the noise input in the eigenbasis
        gam = cy @ V                             # the output row in the eigenbasis
        # stationary covariance in the eigenbasis: P~_il = beta_i conj(beta_l) / (1 - lam_i conj(lam_l));
        # R(m) = c A^m P c = sum_i gam_i lam_i^m (P~ conj(gam))_i  (P = V P~ V^H, c real)
        Pt = np.outer(beta, beta.conj()) / (1.0 - np.outer(lam, lam.conj()))
        alpha = gam * (Pt @ gam.conj())          # R(m) = Re sum_i alpha_i lam_i^m
    return lam, alpha
