"""The closed forms the controller benchmarks are judged against (:mod:`avc.studies.controllers`).

The narrowband (two-weight) FxLMS on a tone, averaged over the double-frequency terms (slow
adaptation), is the phasor recursion of its complex weight W = w_c - j w_s:

    W(n+1) = (1 - mu beta) W(n) - a e^{j phi} (W(n-D) - W_o),   a = mu_eff |S| |Shat| / 2,

with phi = arg S - arg Shat the model's phase error, D the loop's delay in samples, mu_eff = mu (plain) or
mu_bar / (eps + ||r_hat||^2) with ||r_hat||^2 = sum over the lines of |Shat_h|^2 (the cos and sin
references have unit amplitude, power 1/2 each: hence the 1/2 in a). Its characteristic equation
is z^{D+1} - z^D + a e^{j phi} = 0.

* small mu: z = 1 - a e^{j phi} - mu beta, so the envelope's time constant is 1 / (a cos phi + mu beta)
  samples;
* exact: with tonal references the two-weight loop is exactly linear and time-invariant (a notch
  filter around the plant and its delay line, :func:`avc.engine.bounds.multichannel_loop_matrix`); the
  eigenvalue of largest modulus rho of that recursion gives tau = -1 / ln(rho) samples, which holds
  where the first-order form fails (near 90 deg, at larger mu, with the plant's own dynamics);
* the robustness edge: the phase error at which rho reaches 1 (bisection on the exact loop), which
  tends to 90 deg as mu -> 0;
* misadjustment under white sensor noise: a / cos phi (:func:`misadjustment`);
* leakage, exact model: W_beta = W_o |S|^2 / (|S|^2 + 2 beta), so the line attenuation is
  20 log10(1 + |S|^2 / (2 beta)) dB.

Units: samples and seconds as named; angles in degrees at the edges.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

LOG10_E_DB = 20.0 / math.log(10.0)     # dB per neper of amplitude


class DecayPrediction(NamedTuple):
    """The two predictions of one narrowband line's envelope decay (time constants of the amplitude)."""

    a: float                       # mu_eff |S| |Shat| / 2 (per sample)
    tau_small_mu_s: float | None   # 1 / (a cos phi + mu beta) / fs; None when that rate is <= 0
    tau_eigen_s: float | None      # -1 / ln(rho) / fs, rho the loop's spectral radius; None when rho >= 1
    radius: float                  # rho


def effective_mu(mu: float, normalized: bool = False, shat_energy: float = 0.0, eps: float = 1e-12) -> float:
    """mu_eff of the narrowband update: mu, or mu_bar / (eps + ||r_hat||^2) normalised, ``shat_energy``
    = ||r_hat||^2 = the sum over lines and sensors of |Shat|^2 (constant on tonal references)."""
    return mu / (eps + shat_energy) if normalized else mu


def effective_a(mu_eff: float, s_abs: float, shat_abs: float) -> float:
    """a = mu_eff |S| |Shat| / 2 (unit cos and sin references, power 1/2 each)."""
    return 0.5 * mu_eff * s_abs * shat_abs


def loop_poles(arrays, omegas_rad, shat, mu_eff: float, delay_samples: int, leak_factor: float = 1.0) -> tuple:
    """(spectral radius, adaptation radius) of the exact narrowband loop (plant blocks, delay line,
    two-weight notches; :func:`avc.engine.bounds.multichannel_loop_matrix`) at ``mu_eff`` with the model
    gains ``shat`` (K, J, H). The adaptation poles are those that leave the notches' poles on the unit
    circle as mu grows from 0 (matched to them one by one, nearest first): a lightly damped plant mode
    can be slower than the adaptation and set the spectral radius, but not the envelope's decay.
    ``leak_factor``: 1 - mu beta of a leaky update (the notches' poles then start from lam e^{+-j omega_h})."""
    from avc.engine.bounds import multichannel_loop_matrix
    from avc.threads import blas_threads

    shat = np.asarray(shat, dtype=complex)
    with blas_threads():
        ev = np.linalg.eigvals(multichannel_loop_matrix(arrays, omegas_rad, shat, float(mu_eff), int(delay_samples),
                                                        float(leak_factor)))
    # at mu = 0 the notches' poles are lam e^{+-j omega_h}, one pair per (sensor or actuator channel, line)
    K, J = shat.shape[:2]
    notch = [leak_factor * np.exp(sgn * 1j * w) for w in np.atleast_1d(omegas_rad) for sgn in (1, -1)
             for _ in range(min(K, J))]
    free = list(range(len(ev)))
    adapt = []
    for z0 in notch:
        k = min(free, key=lambda i: abs(ev[i] - z0))
        free.remove(k)
        adapt.append(abs(ev[k]))
    return float(np.max(np.abs(ev))), float(max(adapt))


def loop_radius(arrays, omegas_rad, shat, mu_eff: float, delay_samples: int, leak_factor: float = 1.0) -> float:
    """The spectral radius of :func:`loop_poles` (the loop is stable below 1)."""
    return loop_poles(arrays, omegas_rad, shat, mu_eff, delay_samples, leak_factor)[0]


def decay_prediction(a: float, phase_error_deg: float, fs_hz: float, radius: float | None = None,
                     mu_beta: float = 0.0) -> DecayPrediction:
    """The small-mu and (given the loop's spectral ``radius``) the exact time constants [s]."""
    rate = a * math.cos(math.radians(phase_error_deg)) + mu_beta
    small = 1.0 / rate / fs_hz if rate > 0 else None
    eig = -1.0 / math.log(radius) / fs_hz if radius is not None and 0 < radius < 1 else None
    return DecayPrediction(a=float(a), tau_small_mu_s=small, tau_eigen_s=eig,
                           radius=float("nan") if radius is None else float(radius))


def loop_edge_deg(radius_at, lo_deg: float = 0.0, hi_deg: float = 180.0, tol_deg: float = 0.01) -> float | None:
    """The phase error [deg] where ``radius_at(phi_deg)`` (the loop's spectral radius with the model
    rotated by phi) crosses 1, by bisection; None when [lo, hi] does not bracket it."""
    f_lo, f_hi = radius_at(lo_deg) - 1.0, radius_at(hi_deg) - 1.0
    if not (f_lo < 0 <= f_hi):
        return None
    while hi_deg - lo_deg > tol_deg:
        mid = 0.5 * (lo_deg + hi_deg)
        if radius_at(mid) < 1.0:
            lo_deg = mid
        else:
            hi_deg = mid
    return 0.5 * (lo_deg + hi_deg)


def misadjustment(a: float, phase_error_deg: float) -> float | None:
    """First-order misadjustment of the narrowband loop under white sensor noise: the physical error's
    power over the noise's, a / cos phi (None at |phi| >= 90 deg). The weight error is driven by
    mu m2 r_hat (variance mu^2 sigma^2 |Shat|^2 / 2 per weight) and decays at a cos phi per sample, so its
    variance is that over 2 a cos phi; through u = w.r and S it reaches the error as sigma^2 a / cos phi.
    It neglects the double-frequency terms of the update: measured 10 % above it at mu = 0.05 mu_max,
    25 % at 0.1 mu_max (tests/test_controller_benchmark.py)."""
    c = math.cos(math.radians(phase_error_deg))
    return a / c if c > 0 else None


def leak_attenuation_db(beta: float, s, shat=None) -> float | None:
    """The line attenuation [dB] a leak beta leaves: the fixed point W = -conj(Shat) D / (2 beta + conj(Shat) S)
    leaves the residual D 2 beta / (2 beta + conj(Shat) S), so 20 log10|1 + conj(Shat) S / (2 beta)| (with the
    exact model 20 log10(1 + |S|^2 / (2 beta))). None for beta = 0: the attenuation is then limited by noise and
    round-off, not by the leak."""
    if beta <= 0:
        return None
    shat = s if shat is None else shat
    return 20.0 * math.log10(abs(1.0 + np.conj(shat) * s / (2.0 * beta)))


def leak_for_attenuation(attenuation_db: float, s_abs: float) -> float:
    """The leak beta whose closed-form attenuation is ``attenuation_db``: |S|^2 / (2 (10^{A/20} - 1))."""
    return s_abs ** 2 / (2.0 * (10.0 ** (attenuation_db / 20.0) - 1.0))


class EnvelopeFit(NamedTuple):
    """A straight line fitted to an envelope in dB: ``tau_s`` = -20 log10(e) / slope (an amplitude
    decaying as exp(-t/tau)), over ``n_points`` windows between ``t0_s`` and ``t1_s``."""

    tau_s: float | None
    slope_db_per_s: float | None
    n_points: int
    t0_s: float | None
    t1_s: float | None


FIT_TOP_DB = 1.0      # the fit starts once the line is this far below its first window
FIT_FLOOR_DB = 10.0   # and ends this far above the final level (the floor bends the line)


def fit_time_constant(t_s, level_db, final_db: float | None = None, start_db: float | None = None) -> EnvelopeFit:
    """Least-squares line through the envelope ``level_db`` [dB] against ``t_s`` [s] over the decay:
    from the first window ``FIT_TOP_DB`` below ``start_db`` (default the highest of the first fifth of
    the windows: the uncontrolled line, after the plant's own start-up) and after that highest one, to
    the last window still
    ``FIT_FLOOR_DB`` above ``final_db`` (default: the mean power of the last 10 % of the windows);
    the time constant of the amplitude is -20 log10(e) / slope. None where fewer than 3 windows lie in
    that stretch or the line does not fall."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(level_db, dtype=float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    none = EnvelopeFit(None, None, 0, None, None)
    if len(y) < 4:
        return none
    if final_db is None:
        k = max(len(y) // 10, 1)
        final_db = 10 * math.log10(float(np.mean(10 ** (y[-k:] / 10))))
    i_peak = int(np.argmax(y[:max(len(y) // 5, 1)]))
    top = (y[i_peak] if start_db is None else start_db) - FIT_TOP_DB
    bottom = final_db + FIT_FLOOR_DB
    if top <= bottom:
        return none
    below = np.nonzero(y[i_peak:] <= top)[0]
    if not below.size:
        return none
    i0 = i_peak + int(below[0])
    above = np.nonzero(y[i0:] < bottom)[0]
    i1 = i0 + (int(above[0]) if above.size else len(y) - i0)
    if i1 - i0 < 3:
        return none
    slope = float(np.polyfit(t[i0:i1], y[i0:i1], 1)[0])
    if slope >= 0:
        return EnvelopeFit(None, slope, i1 - i0, float(t[i0]), float(t[i1 - 1]))
    return EnvelopeFit(-LOG10_E_DB / slope, slope, i1 - i0, float(t[i0]), float(t[i1 - 1]))


# ------------------------------------------------------------------------------------------ modified FxLMS
# The modified update (avc.engine.modified) adapts on e_mod = e - Shat * u + w . r_hat. With tonal references
# the weights are again an LTI filter of e_mod (the two-weight notch), and so is the term w . r_hat:
# w(n) . r_hat(n) = -mu sum_{i<n} e_mod(i) r_hat(i) . r_hat(n) = -mu |Shat|^2 sum_{i<n} e_mod(i) cos(w (n - i)),
# the notch with the real gain |Shat|^2 in place of Shat. Shat * u through the plant is the model factor P(z)
# applied to the plant's own output (Shat = P S), so the loop is
#     e_mod = e - P(z) e + y2,  u = N_Shat(z) e_mod,  y2 = N_|Shat|^2(z) e_mod,  e = S(z) u.
# With the exact model (P = 1) the plant drops out: z^2 - (2 - mu |Shat|^2) cos(w) z + (1 - mu |Shat|^2) = 0,
# stable exactly for 0 < mu |Shat|^2 < 2 (Jury), whatever the delay.


def modified_exact_radius(mu_eff: float, shat_abs2: float, omega_rad: float) -> float:
    """The largest root modulus of the modified loop with the exact model (one line, one path):
    z^2 - (2 - a2) cos(w) z + (1 - a2), a2 = mu_eff |Shat|^2."""
    a2 = float(mu_eff) * float(shat_abs2)
    return float(np.max(np.abs(np.roots([1.0, -(2.0 - a2) * math.cos(omega_rad), 1.0 - a2]))))


def modified_loop_matrix(arrays, omegas_rad, shat_gains, factor, mu_eff: float, delay_samples: int) -> np.ndarray:
    """State matrix of the modified narrowband loop on the path 0 -> 0 (one actuator, one sensor): the plant's
    blocks (those the sensor sees and the actuator drives), the delay line, two notch states per line and
    len(factor) - 1 past errors for the model factor P(z) = sum_i factor[i] z^-i (Shat = P S; [1.0]: exact).
    ``shat_gains`` (H,) = P(e^{j w_h}) S_h, the filtered references' gains. State order as
    :func:`avc.engine.bounds.multichannel_loop_matrix` (controllable canonical notches), the memory last."""
    a, bu, ce, deu = arrays.a, arrays.bu, arrays.ce, arrays.deu
    keep = (np.any(ce[0] != 0, axis=0)) & (np.any(bu[0] != 0, axis=0))
    n = int(keep.sum())
    D = int(delay_samples)
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    g = np.atleast_1d(np.asarray(shat_gains, dtype=complex)).ravel()
    p = np.atleast_1d(np.asarray(factor, dtype=float))
    nh, nm = len(om), len(p) - 1
    ns = 2 * n + D + 2 * nh + nm
    A = np.zeros((ns, ns))
    idx = np.arange(n)
    A[idx, idx], A[idx, n + idx] = a[0][keep], a[1][keep]
    A[n + idx, idx], A[n + idx, n + idx] = a[2][keep], a[3][keep]
    iz = 2 * n
    A[idx, iz + D - 1], A[n + idx, iz + D - 1] = bu[0, 0][keep], bu[0, 1][keep]
    for m in range(1, D):
        A[iz + m, iz + m - 1] = 1.0
    ig, im_ = iz + D, iz + D + 2 * nh
    row_e = np.zeros(ns)                       # e(n) = C x + d_eu f, f = z_D
    row_e[:n], row_e[n:2 * n] = ce[0, 0][keep], ce[0, 1][keep]
    row_e[iz + D - 1] += deu[0, 0]
    eps_row = (1.0 - p[0]) * row_e             # e_mod = (1 - p0) e - sum_i p_i e(n - i) + y2
    for i in range(1, nm + 1):
        eps_row[im_ + i - 1] -= p[i]
    for h in range(nh):
        r = ig + 2 * h
        c = math.cos(om[h])
        eps_row[r] += -mu_eff * abs(g[h]) ** 2 * c   # y2: the notch with the real gain |Shat_h|^2
        eps_row[r + 1] += mu_eff * abs(g[h]) ** 2
    for h in range(nh):
        r = ig + 2 * h
        A[r, r], A[r, r + 1], A[r + 1, r] = 2.0 * math.cos(om[h]), -1.0, 1.0
        A[r] += eps_row
        A[iz, r] += -mu_eff * float(np.real(np.conj(g[h]) * np.exp(1j * om[h])))   # u = N_Shat e_mod -> z_1
        A[iz, r + 1] += mu_eff * float(np.real(g[h]))
    if nm:
        A[im_] = row_e                          # m_1(n + 1) = e(n)
        for i in range(1, nm):
            A[im_ + i, im_ + i - 1] = 1.0
    return A


def modified_loop_poles(arrays, omegas_rad, shat_gains, factor, mu_eff: float, delay_samples: int,
                        steps: int = 24) -> tuple:
    """(spectral radius, adaptation radius) of :func:`modified_loop_matrix` at ``mu_eff``. The adaptation poles
    are followed from the notch poles e^{+-j w_h} at mu = 0 through ``steps`` equal steps of mu, each matched to
    the nearest pole of the next step: at the large steps the modified loop allows they travel far (real roots,
    further from their start than a lightly damped plant pole is), where matching at the end alone would
    mistake a plant pole for them."""
    from avc.threads import blas_threads

    def eig(mu):
        with blas_threads():
            return np.linalg.eigvals(modified_loop_matrix(arrays, omegas_rad, shat_gains, factor, mu, delay_samples))
    track = [np.exp(sgn * 1j * w) for w in np.atleast_1d(omegas_rad) for sgn in (1, -1)]
    ev = None
    for k in range(1, int(steps) + 1):
        ev = eig(mu_eff * k / steps)
        free = list(range(len(ev)))
        for t, z0 in enumerate(track):
            i = min(free, key=lambda i: abs(ev[i] - z0))
            free.remove(i)
            track[t] = ev[i]
    return float(np.max(np.abs(ev))), float(max(abs(z) for z in track))


def modified_edge_deg(arrays, omega_rad: float, s_gain, mu_eff: float, delay_samples: int, gain: float = 1.0,
                      tol_deg: float = 0.05) -> float | None:
    """The model phase error [deg] at which the modified loop at ``mu_eff`` turns unstable (one line, the
    model (1 + g) e^{-j phi} S made causal by the line factor of :func:`avc.engine.modified.line_factor`)."""
    from avc.engine.modified import line_factor

    def radius(phi):
        r = gain * np.exp(-1j * math.radians(phi))
        p = line_factor([r], [omega_rad])
        return modified_loop_poles(arrays, [omega_rad], [r * s_gain], p, mu_eff, delay_samples)[0]
    return loop_edge_deg(radius, 0.0, 180.0, tol_deg)


def tail_time_constant(ir, lo: float = 1e-3, hi: float = 1e-1) -> float | None:
    """The time constant [samples] of an impulse response's l2 tail T(n) = sqrt(sum_{m >= n} ir_m^2): a line
    fitted to ln T(n) where T(n)/T(0) lies between ``lo`` and ``hi`` (None: fewer than 3 samples there).

    It is the start-up transient of the modified update's model: the references filtered through the FIR
    from n = 0 differ from their steady state by the part of the response not yet reached, and the weights
    (LMS on those references) follow that moving target once they adapt faster than it decays. On a lightly
    damped path it, not the adaptation pole, sets the line envelope's decay."""
    a = np.asarray(ir, dtype=float)
    t = np.sqrt(np.cumsum((a * a)[::-1])[::-1])
    if t[0] <= 0:
        return None
    r = t / t[0]
    k = np.nonzero((r >= lo) & (r <= hi))[0]
    if len(k) < 3:
        return None
    slope = float(np.polyfit(k, np.log(t[k]), 1)[0])
    return -1.0 / slope if slope < 0 else None
