"""numba kernels of the adaptive controllers: arrays and scalars only, no validation.

Sign convention everywhere: e = d + S*u, update w <- (1 - mu beta) w - mu_eff e r_hat.
Normalised step: mu_eff = mu_bar / (eps + ||r_hat||^2).

Buffers use the "double buffer" layout: a history of length L lives in an array of length 2L;
the newest sample is at ``pos`` and at ``pos + L``, so ``buf[pos:pos+L]`` is x(n), x(n-1), ...,
x(n-L+1) without wrapping. ``push`` moves pos one step back (mod L) and writes both copies.

Every kernel has a plain-Python twin in ``avc/reference.py`` (tested to < 1e-12).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from jit_cache import njit

# the per-sample steps are the single source of every update (controllers/steps.py)
from controllers.steps import (FASTMATH, JIT, dot_buf, energy_buf, lms_update, nb_filter, nb_output,  # noqa: F401
                               nb_update, nlms_update, push, step_size)

# numba's cache checks only this file's stamp: what it inlines from steps.py is fingerprinted here, so that a
# change there changes this file too (tests/test_numba_cache.py holds the two together)
SOURCE_DEPENDENCIES = ("controllers/steps.py",)
DEPENDENCY_DIGEST = "7cbf9cc1400bd078"


class FirRecords(NamedTuple):
    """What :func:`fxlms_fir_batch` returns."""

    error: np.ndarray      # (N,) e(n), with the sensor noise
    command: np.ndarray    # (N,) u(n)
    weights: np.ndarray    # (L,) the final weights


class NarrowbandRecords(NamedTuple):
    """What :func:`narrowband_batch` returns: the complex weight of harmonic h is W_h = a_h - j b_h."""

    error: np.ndarray      # (N,)
    command: np.ndarray    # (N,)
    a: np.ndarray          # (H,) final cos weights
    b: np.ndarray          # (H,) final sin weights


class PhasorRecords(NamedTuple):
    """What :func:`phasor_lms_batch` returns (complex)."""

    weights: np.ndarray    # (n_steps + 1,) W(n) from W(0) = w0
    errors: np.ndarray     # (n_steps,) E(n)


class IdentificationRecords(NamedTuple):
    """What :func:`nlms_identify` returns."""

    path_model: np.ndarray  # (m,) the final FIR model Shat
    residual: np.ndarray    # (N,) f(n) = y(n) - Shat . v_buf(n)


@njit(**JIT)
def fxlms_fir_batch(x, d, s, shat, L, mu, beta, eps, normalized, m2):
    """FIR FxLMS with an FIR secondary path (no plant model): the controller-level kernel.

    x (N,) reference, d (N,) disturbance at the error sensor, s (Ms,) true secondary path FIR,
    shat (Mh,) its model, L taps, m2 (N,) sensor noise (or length 0).
    u(n) = w(n).x_buf;  e(n) = d(n) + sum_j s[j] u(n-j) + m2(n);  r_hat(n) = sum_j shat[j] x(n-j);
    w(n+1) = (1 - mu beta) w(n) - mu_eff e(n) r_hat_buf(n). Returns :class:`FirRecords`.
    """
    n_s = x.shape[0]
    ms = s.shape[0]
    mh = shat.shape[0]
    lx = max(L, mh)
    xb = np.zeros(2 * lx)
    rb = np.zeros(2 * L)
    ub = np.zeros(2 * ms)
    w = np.zeros(L)
    e = np.zeros(n_s)
    u = np.zeros(n_s)
    px = 0
    pr = 0
    pu = 0
    leak = 1.0 - mu * beta
    has_m2 = m2.shape[0] > 0
    for n in range(n_s):
        px = push(xb, px, lx, x[n])
        un = dot_buf(w, xb, px, L)
        u[n] = un
        pu = push(ub, pu, ms, un)
        en = d[n] + dot_buf(s, ub, pu, ms)
        if has_m2:
            en += m2[n]
        e[n] = en
        pr = push(rb, pr, L, dot_buf(shat, xb, px, mh))
        g = step_size(mu, normalized, eps, energy_buf(rb, pr, L) if normalized else 0.0)
        lms_update(w, rb, pr, L, leak, g * en)
    return FirRecords(error=e, command=u, weights=w)


@njit(**JIT)
def narrowband_batch(c, sn, d, s, g_re, g_im, mu, beta, eps, normalized, m2):
    """Narrowband FxLMS, two weights per harmonic, Shat a complex gain per harmonic.

    c, sn (H, N): cos and sin references; d (N,); s (Ms,) true secondary path FIR;
    g_re, g_im (H,): Shat(e^{j h w}). Filtered references r_c = Re(G) c - Im(G) s,
    r_s = Im(G) c + Re(G) s. u = sum_h a_h c_h + b_h s_h. Returns :class:`NarrowbandRecords`.
    """
    nh = c.shape[0]
    n_s = c.shape[1]
    ms = s.shape[0]
    ub = np.zeros(2 * ms)
    w = np.zeros(2 * nh)
    cn = np.zeros(nh)
    snn = np.zeros(nh)
    rc = np.zeros(nh)
    rs = np.zeros(nh)
    e = np.zeros(n_s)
    u = np.zeros(n_s)
    pu = 0
    leak = 1.0 - mu * beta
    has_m2 = m2.shape[0] > 0
    for n in range(n_s):
        for h in range(nh):
            cn[h] = c[h, n]
            snn[h] = sn[h, n]
        un = nb_output(w, nh, cn, snn)
        u[n] = un
        pu = push(ub, pu, ms, un)
        en = d[n] + dot_buf(s, ub, pu, ms)
        if has_m2:
            en += m2[n]
        e[n] = en
        nrm = 0.0
        for h in range(nh):
            rc[h], rs[h] = nb_filter(g_re[h], g_im[h], cn[h], snn[h])
            nrm += rc[h] * rc[h] + rs[h] * rs[h]
        g = step_size(mu, normalized, eps, nrm)
        nb_update(w, nh, rc, rs, leak, g * en)
    return NarrowbandRecords(error=e, command=u, a=w[:nh].copy(), b=w[nh:].copy())


@njit(**JIT)
def phasor_lms_batch(d_c, s_c, shat_c, delay, mu, beta, amp, n_steps, w0):
    """The tonal loop in phasor form (complex reference of amplitude ``amp``, rotating frame).

    u(n) = W(n) amp;  E(n) = d_c + s_c u(n - delay);  W(n+1) = (1 - mu beta) W(n) - mu E(n) conj(shat_c amp).
    Characteristic equation z^{D+1} - z^D + a e^{j phi} = 0, a e^{j phi} = mu amp^2 conj(shat_c) s_c
    (beta = 0). Returns :class:`PhasorRecords` (the W and E histories).
    """
    wh = np.zeros(n_steps + 1, dtype=np.complex128)
    eh = np.zeros(n_steps, dtype=np.complex128)
    wh[0] = w0
    leak = 1.0 - mu * beta
    gr = mu * np.conj(shat_c) * amp
    for n in range(n_steps):
        if n - delay >= 0:
            ud = wh[n - delay] * amp
        else:
            ud = 0.0 + 0.0j
        en = d_c + s_c * ud
        eh[n] = en
        wh[n + 1] = leak * wh[n] - gr * en
    return PhasorRecords(weights=wh, errors=eh)


@njit(**JIT)
def nlms_identify(v, y, m, mu_bar, eps):
    """Offline identification of an FIR model (m taps) of the path v -> y by normalised LMS.

    f(n) = y(n) - shat . v_buf(n);  shat <- shat + mu_bar f v_buf / (eps + ||v_buf||^2).
    Returns :class:`IdentificationRecords` (shat, f)."""
    n_s = v.shape[0]
    vb = np.zeros(2 * m)
    sh = np.zeros(m)
    f = np.zeros(n_s)
    pv = 0
    for n in range(n_s):
        pv = push(vb, pv, m, v[n])
        fn = y[n] - dot_buf(sh, vb, pv, m)
        f[n] = fn
        nlms_update(sh, vb, pv, m, mu_bar * fn / (eps + energy_buf(vb, pv, m)))
    return IdentificationRecords(path_model=sh, residual=f)
