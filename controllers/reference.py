"""Plain-Python (no numba) references of every kernel in ``controllers/_kernels.py``.

Written for clarity, with explicit histories instead of double buffers; the tests check that the
kernels equal these to < 1e-12 on short random inputs.
"""
from __future__ import annotations

import numpy as np


def _hist(seq, n, length):
    """[seq[n], seq[n-1], ..., seq[n-length+1]] with zeros before the start."""
    return np.array([seq[n - k] if n - k >= 0 else 0.0 for k in range(length)])


def fxlms_fir_batch(x, d, s, shat, L, mu, beta, eps, normalized, m2):
    n_s = len(x)
    w = np.zeros(L)
    e = np.zeros(n_s)
    u = np.zeros(n_s)
    r = np.zeros(n_s)
    for n in range(n_s):
        u[n] = float(np.dot(w, _hist(x, n, L)))
        e[n] = d[n] + float(np.dot(s, _hist(u, n, len(s)))) + (m2[n] if len(m2) else 0.0)
        r[n] = float(np.dot(shat, _hist(x, n, len(shat))))
        rv = _hist(r, n, L)
        g = mu / (eps + float(rv @ rv)) if normalized else mu
        w = (1.0 - mu * beta) * w - g * e[n] * rv
    return e, u, w


def narrowband_batch(c, sn, d, s, g_re, g_im, mu, beta, eps, normalized, m2):
    nh, n_s = c.shape
    a = np.zeros(nh)
    b = np.zeros(nh)
    e = np.zeros(n_s)
    u = np.zeros(n_s)
    for n in range(n_s):
        u[n] = float(a @ c[:, n] + b @ sn[:, n])
        e[n] = d[n] + float(np.dot(s, _hist(u, n, len(s)))) + (m2[n] if len(m2) else 0.0)
        rc = g_re * c[:, n] - g_im * sn[:, n]
        rs = g_im * c[:, n] + g_re * sn[:, n]
        g = mu / (eps + float(rc @ rc + rs @ rs)) if normalized else mu
        a = (1.0 - mu * beta) * a - g * e[n] * rc
        b = (1.0 - mu * beta) * b - g * e[n] * rs
    return e, u, a, b


def phasor_lms_batch(d_c, s_c, shat_c, delay, mu, beta, amp, n_steps, w0):
    wh = [complex(w0)]
    eh = []
    for n in range(n_steps):
        ud = wh[n - delay] * amp if n - delay >= 0 else 0j
        en = d_c + s_c * ud
        eh.append(en)
        wh.append((1.0 - mu * beta) * wh[n] - mu * np.conj(shat_c) * amp * en)
    return np.array(wh), np.array(eh)


def nlms_identify(v, y, m, mu_bar, eps):
    sh = np.zeros(m)
    f = np.zeros(len(v))
    for n in range(len(v)):
        vv = _hist(v, n, m)
        f[n] = y[n] - float(sh @ vv)
        sh = sh + mu_bar * f[n] * vv / (eps + float(vv @ vv))
    return sh, f
