"""The modified FxLMS's model and bound (Bjarnason 1992; Kim & Park 1994; docs/fxlms.rst).

The modified update estimates the disturbance with the model, d_hat_k = e_k - sum_j Shat_kj * (u_j + v_j),
and adapts on the error the current weights would give, e_mod_k = d_hat_k + sum_j w_j . r_hat_kj. Both
sides of e_mod go through one time-domain model, the FIR ``Shat`` the kernel already filters with
(``LoopSettings.shat_fir``): the references through it give r_hat, the commands through it Shat * u, so the
two agree sample by sample, transients included.

* The exact model is the plant's own impulse response from command to sensor, the computational delay
  included, truncated where its tail is negligible: :func:`model_length` (the l1 norm of what is cut off at
  most :data:`TAIL_L1` of the whole, so |d_hat - d| <= TAIL_L1 ||S||_1 max|u|).
* A model error given at the lines (a phase error, a gain error, per-line gains, an extra delay) becomes a
  causal FIR factor on the exact response, Shat = P * S with P(z) = sum_{i < 2H} p_i z^-i solved so that
  P(e^{j w_h}) = Shat_h / S_h at each of the H lines exactly (:func:`line_factor`). For one line and a phase
  error phi that is Shat = (alpha + beta z^-1) S, beta = sin(phi) / sin(w), alpha = cos(phi) - beta cos(w).
* The bound (:func:`modified_bound`): with the exact model the weights follow plain LMS on (r_hat, d); each
  quadrature pair has r_hat_c^2 + r_hat_s^2 = |Shat_h|^2 at every sample (steady state), so the update never
  expands the weight error while mu sum |Shat|^2 <= 2 (the regressors' energy, constant), for any J, K, H;
  for one line, one actuator and one sensor that is exactly where the loop turns unstable. A model error puts
  (S - Shat) * u back into d_hat, and with it the delay: the bound then holds no longer (the benchmark's
  theory, :func:`avc.studies.controller_theory.modified_loop_matrix`, finds the true poles).
"""
from __future__ import annotations

import math

import numpy as np

from avc.engine.bounds import StabilityBound
from avc.engine.paths import impulse_responses
from avc.errors import InputError
from controllers.fxlms import fir_response

TAIL_L1 = 1e-6            # the exact model's cut: the l1 norm of the dropped tail over the whole response's
MIN_TAPS, MAX_TAPS = 64, 1 << 18


def model_length(plant, delay_samples: int, tol: float = TAIL_L1) -> int:
    """The taps (a power of two, MIN_TAPS .. MAX_TAPS) after which every path's impulse response has an l1
    tail of at most ``tol`` of its l1 norm. The response is computed to twice that length at least, so the
    tail is measured, not extrapolated; InputError when MAX_TAPS do not reach it (a path that barely decays)."""
    n = 4096
    while True:
        ir = impulse_responses(plant, n, int(delay_samples))          # (K, J, n)
        a = np.abs(ir)
        total = np.maximum(a.sum(axis=2), 1e-300)
        m = MIN_TAPS
        while m <= n // 2:
            if np.all(a[:, :, m:].sum(axis=2) <= tol * total):
                return m
            m *= 2
        if n >= MAX_TAPS:
            raise InputError(f"modified: the secondary path's impulse response has not decayed to {tol:g} of its l1 "
                             f"norm within {MAX_TAPS // 2} samples; the modified FxLMS needs a time-domain model",
                             parameter="modified")
        n *= 2


def line_factor(ratios, omegas_rad) -> np.ndarray:
    """(2H,) real taps p of P(z) = sum_i p_i z^-i with P(e^{j w_h}) = ratios[h] at each of the H lines (a
    square real system: 2H equations, 2H unknowns; lines at 0 or pi are refused)."""
    r = np.atleast_1d(np.asarray(ratios, dtype=complex))
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    if np.any(np.abs(np.sin(om)) < 1e-9):
        raise InputError("modified: a line at 0 or fs/2 cannot carry a model phase error", parameter="modified")
    k = np.arange(2 * len(om))
    E = np.exp(-1j * om[:, None] * k[None, :])
    return np.linalg.solve(np.vstack([E.real, E.imag]), np.concatenate([r.real, r.imag]))


def model_fir(ir, ratios, omegas_rad, taps: int) -> np.ndarray:
    """The FIR model P * S of one path (``ir`` its exact response, at least ``taps`` long) truncated to
    ``taps`` (P of :func:`line_factor`, exact at the lines)."""
    ir = np.asarray(ir, dtype=float)[:taps]
    return np.convolve(line_factor(ratios, omegas_rad), ir)[:taps]


def modified_models(plant, dc: int, ratios, omegas_rad) -> np.ndarray:
    """(K, J, M) the FIR models of the modified FxLMS: the exact responses of ``plant`` (the controlled plant,
    or a model plant) times the line factor of ``ratios`` (K, J, H) = Shat / S at the lines (None: exact)."""
    M = model_length(plant, dc)
    ir = impulse_responses(plant, M, dc)
    K, J = ir.shape[:2]
    out = np.zeros((K, J, M))
    for k in range(K):
        for j in range(J):
            out[k, j] = ir[k, j] if ratios is None else model_fir(ir[k, j], ratios[k, j], omegas_rad, M)
    return out


def modified_mu_max(gains, normalized: bool = False, eps: float = 0.0) -> float:
    """The modified FxLMS's bound: 2 / sum |Shat|^2 over sensors, actuators and lines (normalised: on mu_bar,
    2 (eps + sum |Shat|^2) / sum |Shat|^2)."""
    energy = float(np.sum(np.abs(np.asarray(gains)) ** 2))
    mu = 2.0 / max(energy, 1e-300)
    return mu * (eps + energy) if normalized else mu


def modified_bound(config, shat_fir_models, omegas_by_f, s_true, delay_samples: int) -> StabilityBound:
    """The :class:`~avc.engine.bounds.StabilityBound` of the modified update: :func:`modified_mu_max` of the
    model's gains, the smallest over the frequencies of ``omegas_by_f`` (a list of (H,) line frequencies
    [rad/sample]: the run-up's sample of the ramp, or the one constant speed)."""
    mu_max = math.inf
    g_last = None
    for om in omegas_by_f:
        g = np.stack([np.stack([fir_response(shat_fir_models[k, j], om) for j in range(shat_fir_models.shape[1])])
                      for k in range(shat_fir_models.shape[0])])
        mu_max = min(mu_max, modified_mu_max(g, config.normalized, config.eps))
        g_last = g
    phi = np.rad2deg(np.angle(s_true / g_last))
    rule = ("modified FxLMS: mu_max = 2 / sum|Shat|^2 (LMS on the model's filtered references: never expanding "
            "with the exact model, exact for one line, actuator and sensor; a model error brings the path delay "
            "back and lowers the true bound)")
    if config.normalized:
        rule += "; normalised: on mu_bar"
    return StabilityBound(mu_max=float(mu_max), mu_default=config.mu_fraction * float(mu_max),
                          mu_max_phasor=float(mu_max), method="exact", a_max=(), delay_samples=int(delay_samples),
                          effective_delay_samples=(), phase_error_deg=tuple(phi.ravel().tolist()), rule=rule)
