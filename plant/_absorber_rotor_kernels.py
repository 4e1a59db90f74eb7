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

from typing import NamedTuple

import numpy as np
from jit_cache import njit

# LLVM may reassociate sums (the modal dot products then vectorise) and fuse multiply-adds, which
# speeds the integration up well past the house's 15 % (benchmarks/NOTES.md) and moves the housing
# levels at round-off only. The order of the sums follows the CPU's vector width, so the round-off
# may differ from one CPU to another (as LAPACK's does). No assumption about NaN or inf (fastmath's
# nnan/ninf are left out: a diverging run still shows as one).
FASTMATH = {"reassoc", "contract"}


class RotorAbsorberRecords(NamedTuple):
    """What :func:`rk4_rotor_absorber` returns (SI): the saved samples, each (n_save,), and the final state."""

    t_s: np.ndarray
    housing_m: np.ndarray            # housing displacement from the kept modes (no static correction)
    housing_accel_m_s2: np.ndarray
    x_m: np.ndarray                  # absorber sliding x
    gear_rate_rad_s: np.ndarray      # theta_g'
    torque_nm: np.ndarray            # the absorber's torque on the gear T_a
    q: np.ndarray                    # the final state: modal q (n,), q' (n,), absorber x, x'
    qd: np.ndarray
    x: float
    xd: float


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def _te(t, amp, ph, wm, kind):
    if kind == 1:
        return amp[0]
    e = 0.0
    for j in range(amp.shape[0]):
        e += amp[j] * np.cos((j + 1) * wm * t + ph[j])
    return e


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def _accel(e, q, qd, x, xd, w2, tzw, b_te, phi_g, g, m, r, k, c, locked, dqd, out):
    """q'' into dqd without the absorber's torque, which it returns (T_a; 0 when locked) with x'' in
    out[2] and theta_g' in out[0], T_a in out[1]: the caller adds phi_g T_a to dqd in its next pass.
    ``e``: the TE at this time."""
    n = q.shape[0]
    a0 = 0.0
    thd = 0.0
    for i in range(n):
        dqd[i] = -w2[i] * q[i] - tzw[i] * qd[i] + b_te[i] * e
        a0 += phi_g[i] * dqd[i]
        thd += phi_g[i] * qd[i]
    out[0] = thd
    if locked:
        out[1] = 0.0
        out[2] = 0.0
        return 0.0
    a = m * x * x + 2.0 * m * r * x
    b = 2.0 * m * (r + x) * xd * thd
    ta = -(a * a0 + b) / (1.0 + a * g)
    out[1] = ta
    out[2] = (-c * xd - k * x + m * (r + x) * thd * thd) / m
    return ta


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def rk4_rotor_absorber(q0, qd0, x0, xd0, w2, tzw, b_te, phi_g, c_h, amp, ph, wm, kind,
                       m, r, k, c, locked, h, n_steps, save_every):
    """Integrate n_steps of size h; save every ``save_every`` steps (and the first sample).

    Returns :class:`RotorAbsorberRecords`: t, housing displacement and acceleration, x, theta_g', T_a,
    each (n_save,), and the final state (q, q', x, x').

    Each stage is :func:`_accel` plus phi_g T_a, added in the pass that forms the next stage; q' of a
    stage is its velocity (not copied); the two half-step stages share one TE value; a saved sample
    reuses the first stage of its step. The records and the final state equal the plain-Python RK4
    (avc.reference.rotor_absorber_rk4_reference) to 1e-12 (tests/test_absorber_rotor.py); the sums are in an
    order of LLVM's choosing (FASTMATH), so they differ from it, and from the kernel before, by round-off.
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
    k1v = np.empty(n); k2v = np.empty(n); k3v = np.empty(n); k4v = np.empty(n)
    tq = np.empty(n); v2 = np.empty(n); v3 = np.empty(n); v4 = np.empty(n)
    out = np.empty(3)
    j = 0
    for step in range(n_steps + 1):
        last = step == n_steps
        save = step % save_every == 0
        if last and not save:
            break
        t = step * h
        # stage 1 (at t; also the saved sample of this step, and the last sample alone)
        ta = _accel(_te(t, amp, ph, wm, kind), q, qd, x, xd, w2, tzw, b_te, phi_g, g, m, r, k, c, locked,
                    k1v, out)
        a1 = out[2]
        for i in range(n):
            k1v[i] += phi_g[i] * ta
            tq[i] = q[i] + 0.5 * h * qd[i]
            v2[i] = qd[i] + 0.5 * h * k1v[i]
        if save:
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
        if last:
            break
        v1 = xd
        e_half = _te(t + 0.5 * h, amp, ph, wm, kind)
        # stage 2 (at t + h/2)
        ta = _accel(e_half, tq, v2, x + 0.5 * h * v1, xd + 0.5 * h * a1, w2, tzw, b_te, phi_g, g, m, r, k, c,
                    locked, k2v, out)
        a2 = out[2]
        vx2 = xd + 0.5 * h * a1
        for i in range(n):
            k2v[i] += phi_g[i] * ta
            tq[i] = q[i] + 0.5 * h * v2[i]
            v3[i] = qd[i] + 0.5 * h * k2v[i]
        # stage 3 (at t + h/2)
        ta = _accel(e_half, tq, v3, x + 0.5 * h * vx2, xd + 0.5 * h * a2, w2, tzw, b_te, phi_g, g, m, r, k, c,
                    locked, k3v, out)
        a3 = out[2]
        vx3 = xd + 0.5 * h * a2
        for i in range(n):
            k3v[i] += phi_g[i] * ta
            tq[i] = q[i] + h * v3[i]
            v4[i] = qd[i] + h * k3v[i]
        # stage 4 (at t + h)
        ta = _accel(_te(t + h, amp, ph, wm, kind), tq, v4, x + h * vx3, xd + h * a3, w2, tzw, b_te, phi_g, g,
                    m, r, k, c, locked, k4v, out)
        a4 = out[2]
        vx4 = xd + h * a3
        for i in range(n):
            k4v[i] += phi_g[i] * ta
            q[i] += h / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
            qd[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i])
        if not locked:
            x += h / 6.0 * (v1 + 2.0 * vx2 + 2.0 * vx3 + vx4)
            xd += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return RotorAbsorberRecords(t_s=ts, housing_m=yh, housing_accel_m_s2=ah, x_m=xs, gear_rate_rad_s=ws,
                                torque_nm=tas, q=q, qd=qd, x=x, xd=xd)
