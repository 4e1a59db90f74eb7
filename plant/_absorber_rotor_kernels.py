"""Numba kernel: the FE rotor (modal) with the internal-resonance absorber on the driven gear.

Private module (arrays and scalars only); ``plant.absorber_rotor`` validates, builds and wraps.

State: modal q (n), q' (n), absorber x, x' (m, m/s). The rigid-body roll carries the spin, so the
gear rate theta_g' = phi_g . q' includes the mean speed. Equations (SI):

    q''  = -w^2 q - 2 zeta w q' + b_te e(t) + phi_g T_a
    T_a  = -(m x^2 + 2 m r x) theta_g'' - 2 m (r + x) x' theta_g'     (m r^2 is already in M)
    m x'' + c x' + k x = m (r + x) theta_g'^2

theta_g'' = phi_g . q'' contains T_a, solved in closed form:
    T_a = -(a A0 + b) / (1 + a g),  a = m x^2 + 2 m r x,  b = 2 m (r + x) x' theta_g',
    A0 = phi_g . (-w^2 q - 2 zeta w q' + b_te e),  g = phi_g . phi_g.

TE: e(t) = sum_h amp_h cos(h w_m t + ph_h) (kind 0) or a step e(t) = amp_0 for t >= 0 (kind 1).
Integrator: classical RK4 at fixed step h.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _te(t, amp, ph, wm, kind):
    if kind == 1:
        return amp[0]
    e = 0.0
    for j in range(amp.shape[0]):
        e += amp[j] * np.cos((j + 1) * wm * t + ph[j])
    return e


@njit(cache=True, nogil=True)
def _deriv(t, q, qd, x, xd, w2, tzw, b_te, phi_g, g, amp, ph, wm, kind, m, r, k, c, locked,
           dq, dqd, out):
    """Fills dq (=q'), dqd (=q''); returns x'' and writes [theta_g', T_a] into out."""
    n = q.shape[0]
    e = _te(t, amp, ph, wm, kind)
    a0 = 0.0
    thd = 0.0
    for i in range(n):
        dqd[i] = -w2[i] * q[i] - tzw[i] * qd[i] + b_te[i] * e
        a0 += phi_g[i] * dqd[i]
        thd += phi_g[i] * qd[i]
        dq[i] = qd[i]
    if locked:
        out[0] = thd
        out[1] = 0.0
        return 0.0
    a = m * x * x + 2.0 * m * r * x
    b = 2.0 * m * (r + x) * xd * thd
    ta = -(a * a0 + b) / (1.0 + a * g)
    for i in range(n):
        dqd[i] += phi_g[i] * ta
    out[0] = thd
    out[1] = ta
    return (-c * xd - k * x + m * (r + x) * thd * thd) / m


@njit(cache=True, nogil=True)
def rk4_rotor_absorber(q0, qd0, x0, xd0, w2, tzw, b_te, phi_g, c_h, amp, ph, wm, kind,
                       m, r, k, c, locked, h, n_steps, save_every):
    """Integrate n_steps of size h; save every ``save_every`` steps (and the first sample).

    Returns (t, housing displacement, housing acceleration, x, theta_g', T_a), each (n_save,),
    and the final state (q, q', x, x').
    """
    n = q0.shape[0]
    g = 0.0
    for i in range(n):
        g += phi_g[i] * phi_g[i]
    q = q0.copy()
    qd = qd0.copy()
    x = x0
    xd = xd0
    n_save = n_steps // save_every + 1
    ts = np.empty(n_save)
    yh = np.empty(n_save)
    ah = np.empty(n_save)
    xs = np.empty(n_save)
    ws = np.empty(n_save)
    tas = np.empty(n_save)
    k1q = np.empty(n); k1v = np.empty(n); k2q = np.empty(n); k2v = np.empty(n)
    k3q = np.empty(n); k3v = np.empty(n); k4q = np.empty(n); k4v = np.empty(n)
    tq = np.empty(n); tv = np.empty(n)
    out = np.empty(2)
    j = 0
    t = 0.0
    for step in range(n_steps + 1):
        if step % save_every == 0:
            _deriv(t, q, qd, x, xd, w2, tzw, b_te, phi_g, g, amp, ph, wm, kind, m, r, k, c, locked,
                         k1q, k1v, out)
            s_y = 0.0
            s_a = 0.0
            for i in range(n):
                s_y += c_h[i] * q[i]
                s_a += c_h[i] * k1v[i]
            ts[j] = t
            yh[j] = s_y
            ah[j] = s_a
            xs[j] = x
            ws[j] = out[0]
            tas[j] = out[1]
            j += 1
        if step == n_steps:
            break
        t = step * h
        a1 = _deriv(t, q, qd, x, xd, w2, tzw, b_te, phi_g, g, amp, ph, wm, kind, m, r, k, c, locked,
                    k1q, k1v, out)
        v1 = xd
        for i in range(n):
            tq[i] = q[i] + 0.5 * h * k1q[i]
            tv[i] = qd[i] + 0.5 * h * k1v[i]
        a2 = _deriv(t + 0.5 * h, tq, tv, x + 0.5 * h * v1, xd + 0.5 * h * a1, w2, tzw, b_te, phi_g, g,
                    amp, ph, wm, kind, m, r, k, c, locked, k2q, k2v, out)
        v2 = xd + 0.5 * h * a1
        for i in range(n):
            tq[i] = q[i] + 0.5 * h * k2q[i]
            tv[i] = qd[i] + 0.5 * h * k2v[i]
        a3 = _deriv(t + 0.5 * h, tq, tv, x + 0.5 * h * v2, xd + 0.5 * h * a2, w2, tzw, b_te, phi_g, g,
                    amp, ph, wm, kind, m, r, k, c, locked, k3q, k3v, out)
        v3 = xd + 0.5 * h * a2
        for i in range(n):
            tq[i] = q[i] + h * k3q[i]
            tv[i] = qd[i] + h * k3v[i]
        a4 = _deriv(t + h, tq, tv, x + h * v3, xd + h * a3, w2, tzw, b_te, phi_g, g,
                    amp, ph, wm, kind, m, r, k, c, locked, k4q, k4v, out)
        v4 = xd + h * a3
        for i in range(n):
            q[i] += h / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i])
            qd[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i])
        if not locked:
            x += h / 6.0 * (v1 + 2.0 * v2 + 2.0 * v3 + v4)
            xd += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        t = (step + 1) * h
    return ts, yh, ah, xs, ws, tas, q, qd, x, xd
