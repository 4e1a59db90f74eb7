"""The FxLMS closed loop on a discrete modal plant, sample by sample, in one numba loop.

Per sample n (the order matters; it defines the delays):

1. the actuator force f(n) = sat(u_tot(n - D_c)) comes out of the computational-delay line
   (D_c >= 1 samples, default 1: the command computed at sample n is applied from sample n + 1);
2. plant outputs at the sample instant: error e(n) = housing acceleration + m2(n) [m/s^2], and the
   total actuator-coordinate displacement x_r(n) [m or rad];
3. the plant state advances exactly over the sample: f(n) held (ZOH: the DAC holds the command) and,
   the TE as the continuous tones it physically is (:func:`exact_te_plant`; a ZOH TE would alias its
   images through the stiff mesh path, -15 % at 800 Hz), at constant speed with the exact tone gains,
   during a run-up with the same gains at the instantaneous frequency (interpolated on a grid);
4. the controller reads the reference (tachometer phase, + m1) and gives u(n) = w(n) . x(n);
5. the weights update with e(n): w(n+1) = (1 - mu beta) w(n) - mu_eff e(n) r_hat(n);
6. u_tot(n) = u(n) + v(n) (probe / auxiliary noise) enters the delay line.

So the secondary path the controller sees is S(z) = z^{-D_c} H_acc(z) (the ZOH acceleration FRF with its
direct feedthrough), and in the phasor model of fxlms.md result 3 the delay is D = D_c. Every result
states ``delay_samples``.

Units: SI inside (s, N or N m, m, m/s^2); Hz and dB only in the result's reported fields.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, asdict

import numpy as np
from numba import njit

from avc.errors import InputError, StabilityError
from controllers import _kernels as K
from controllers.fxlms import (ControllerInputError, FxLMSConfig, fir_matching,
                               fir_response, phasor_a_max)
from plant.discrete import DiscreteModalPlant
from plant.excitation import MeshExcitation, noise_rms_for_snr

JIT = K.JIT

# integer parameter slots
I_FORM, I_L, I_NORM, I_SHMODE, I_IDMODE, I_NON, I_NTAIL, I_DEC, I_NB, I_DC, I_M = range(11)
# float parameter slots (7..9 optional: an fp of length 7 means no voltage limit)
F_MU, F_BETA, F_EPS, F_MUID, F_FSAT, F_ELIM, F_ULIM, F_KP, F_SLO, F_SHI = range(10)
FORM_OFF, FORM_FIR, FORM_NB = -1, 0, 1


@njit(**JIT)
def _closed_loop_kernel(P, dsc, te, phase, harm, g_re, g_im, shat0, w0, m1, m2, v, ip, fp):
    """The loop. P (11, n_modes): a11, a12, a21, a22, g1, g2, b_te, b_act, hq, hqd, cx;
    dsc (4,): housing-acc feedthrough of te and f, actuator-displacement feedthrough of te and f.
    The exact TE (:func:`exact_te_plant`): dsc[4] = n_te tones, dsc[5:5+n_te] their orders; at constant
    speed P has 4 rows per tone (11 + 4h ..); in a run-up dsc[5+n_te:8+n_te] = (n_grid, u0, du) and P
    has 4 rows per tone and grid node (11 + 4 (h n_grid + k) ..), cubic-Lagrange-interpolated at the
    grid position u(n) = u0 + n du of the instantaneous mesh frequency (:func:`te_gain_table`).
    te, phase (N,); harm (H,); g_re, g_im (H,) the narrowband model gains, or (H*N,) per-sample gains
    (index h*N + n: a run-up's model at the instantaneous frequency); shat0 (M,); w0 (L or 2H,);
    m1 (R, N or 0); m2, v (N or 0).
    Saturation: f is clamped to [-fsat, fsat]; then, if fp has the slots F_KP, F_SLO, F_SHI (stack
    stiffness K_p [N/m] and free-stroke limits d33 V_lo, d33 V_hi [m]), to the stack-voltage window
    K_p (d33 V_lo - x_r) <= f <= K_p (d33 V_hi - x_r) with the x_r of this sample (x_r = xr0 + x_f f,
    so the bounds are divided by 1 + K_p x_f). The voltage window wins if the two are disjoint.
    The same window is imposed at the end of the hold, with x_r(n+1) = X1 + b1 f (b1 the one-sample
    displacement response to f): implicit in f, so a saturated stack acts as the stiff spring K_p it is
    without the explicit-spring instability (the clamp on x_r(n) alone diverges within a millisecond
    on the c4 rotor: K_p = 4e8 N/m fed back one sample late). If the two windows are disjoint the
    end-of-hold one wins (the x_r(n) one can then be exceeded by the sample's change of x_r).
    Returns (lc, e_dec, f_dec, x_dec, tail_e, tail_f, tail_x, w, shat, n_done, diverged, tail_y, n_sat):
    e is the measured error (with m2), y the physical housing acceleration, n_sat (2,) the number of
    samples at which the force / the voltage clamp changed f."""
    a11 = P[0]
    a12 = P[1]
    a21 = P[2]
    a22 = P[3]
    g1 = P[4]
    g2 = P[5]
    bte = P[6]
    bac = P[7]
    hq = P[8]
    hqd = P[9]
    cx = P[10]
    nm = a11.shape[0]
    d_te = dsc[0]
    d_f = dsc[1]
    x_te = dsc[2]
    x_f = dsc[3]
    form = ip[I_FORM]
    L = ip[I_L]
    normalized = ip[I_NORM] != 0
    shmode = ip[I_SHMODE]
    idmode = ip[I_IDMODE]
    n_on = ip[I_NON]
    n_tail = ip[I_NTAIL]
    dec = ip[I_DEC]
    nb = ip[I_NB]
    dc = ip[I_DC]
    M = ip[I_M]
    mu = fp[F_MU]
    leak = 1.0 - fp[F_MU] * fp[F_BETA]
    eps = fp[F_EPS]
    mu_id = fp[F_MUID]
    fsat = fp[F_FSAT]
    elim = fp[F_ELIM]
    ulim = fp[F_ULIM]
    N = te.shape[0]
    nh = harm.shape[0]
    vlim = False
    kp = 0.0
    s_lo = -math.inf
    s_hi = math.inf
    if fp.shape[0] > F_SHI:
        kp = fp[F_KP]
        s_lo = fp[F_SLO]
        s_hi = fp[F_SHI]
        vlim = s_lo > -math.inf or s_hi < math.inf
    kx = 1.0 + kp * dsc[3]
    b1 = 0.0                       # x_r(n+1) per unit f(n): the one-sample displacement response
    for i in range(nm):
        b1 += cx[i] * g1[i] * bac[i]
    kb = 1.0 + kp * b1
    g_ps = g_re.shape[0] > nh      # per-sample model gains
    n_sat = np.zeros(2, dtype=np.int64)
    nte = 0
    if dsc.shape[0] > 4:
        nte = int(dsc[4])
    ngrid = 0                      # run-up exact TE: grid nodes per tone (0 = constant-speed rows)
    u0 = 0.0
    du = 0.0
    if dsc.shape[0] > 5 + nte:
        ngrid = int(dsc[5 + nte])
        u0 = dsc[6 + nte]
        du = dsc[7 + nte]
    nte_cs = nte if ngrid == 0 else 0   # tones entered with the constant-speed rows
    tc = np.zeros(nte)
    tsn = np.zeros(nte)
    has_m1 = m1.shape[1] > 0
    has_m2 = m2.shape[0] > 0
    has_v = v.shape[0] > 0

    q = np.zeros(nm)
    qd = np.zeros(nm)
    ring = np.zeros(dc)
    w = w0.copy()
    sh = shat0.copy()
    lx = max(L, M)
    xb = np.zeros(2 * lx)
    rb = np.zeros(2 * L)
    vb = np.zeros(2 * M)
    cb = np.zeros((2 * nh, 2 * M))
    rc = np.zeros(nh)
    rs = np.zeros(nh)
    px = 0
    pr = 0
    pv = 0
    pc = 0
    lc = np.zeros(N // nb + 1)
    nd = N // dec + 1
    e_dec = np.zeros(nd)
    f_dec = np.zeros(nd)
    x_dec = np.zeros(nd)
    nt = max(N - n_tail, 0)
    tail_e = np.zeros(nt)
    tail_f = np.zeros(nt)
    tail_x = np.zeros(nt)
    tail_y = np.zeros(nt)
    diverged = False
    n_done = N
    for n in range(N):
        # 1. actuator force from the delay line
        slot = n % dc
        f = ring[slot]
        ten = te[n]
        if f > fsat:
            f = fsat
            n_sat[0] += 1
        elif f < -fsat:
            f = -fsat
            n_sat[0] += 1
        if vlim:   # stack-voltage window from this sample's x_r (a separate reduction: keeps SIMD)
            xr0 = x_te * ten
            for i in range(nm):
                xr0 += cx[i] * q[i]
            flo = kp * (s_lo - xr0) / kx
            fhi = kp * (s_hi - xr0) / kx
            if f > fhi:
                f = fhi
                n_sat[1] += 1
            elif f < flo:
                f = flo
                n_sat[1] += 1
        for h in range(nte):
            ph = dsc[5 + h] * phase[n]
            tc[h] = math.cos(ph)
            tsn[h] = math.sin(ph)
        # 2.-3. outputs and ZOH state update, fused over modes
        y = d_te * ten + d_f * f
        xr = x_te * ten + x_f * f
        for i in range(nm):
            q0 = q[i]
            q1 = qd[i]
            y += hq[i] * q0 + hqd[i] * q1
            xr += cx[i] * q0
            um = bte[i] * ten + bac[i] * f
            q[i] = a11[i] * q0 + a12[i] * q1 + g1[i] * um
            qd[i] = a21[i] * q0 + a22[i] * q1 + g2[i] * um
        if ngrid > 0:   # run-up: the exact tone gains at the instantaneous frequency (cubic Lagrange)
            u = u0 + n * du
            k0 = int(math.floor(u)) - 1
            if k0 < 0:
                k0 = 0
            elif k0 > ngrid - 4:
                k0 = ngrid - 4
            x = u - (k0 + 1)
            wa = -x * (x - 1.0) * (x - 2.0) / 6.0
            wb = (x + 1.0) * (x - 1.0) * (x - 2.0) / 2.0
            wc = -(x + 1.0) * x * (x - 2.0) / 2.0
            wd = (x + 1.0) * x * (x - 1.0) / 6.0
            for h in range(nte):
                r0 = 11 + 4 * (h * ngrid + k0)
                ch = tc[h]
                sh_ = tsn[h]
                for i in range(nm):
                    gqr = wa * P[r0, i] + wb * P[r0 + 4, i] + wc * P[r0 + 8, i] + wd * P[r0 + 12, i]
                    gqi = wa * P[r0 + 1, i] + wb * P[r0 + 5, i] + wc * P[r0 + 9, i] + wd * P[r0 + 13, i]
                    gdr = wa * P[r0 + 2, i] + wb * P[r0 + 6, i] + wc * P[r0 + 10, i] + wd * P[r0 + 14, i]
                    gdi = wa * P[r0 + 3, i] + wb * P[r0 + 7, i] + wc * P[r0 + 11, i] + wd * P[r0 + 15, i]
                    q[i] += gqr * ch - gqi * sh_
                    qd[i] += gdr * ch - gdi * sh_
        for h in range(nte_cs):   # exact increments of the continuous TE tones (separate loop: keeps SIMD)
            gqr = P[11 + 4 * h]
            gqi = P[12 + 4 * h]
            gdr = P[13 + 4 * h]
            gdi = P[14 + 4 * h]
            ch = tc[h]
            sh_ = tsn[h]
            for i in range(nm):
                q[i] += gqr[i] * ch - gqi[i] * sh_
                qd[i] += gdr[i] * ch - gdi[i] * sh_
        if vlim:   # the same window at the end of the hold, x_r(n+1) = X1 + b1 (f' - f): implicit in f'
            x1 = 0.0
            for i in range(nm):
                x1 += cx[i] * q[i]
            f2 = f
            hi2 = kp * (s_hi - x1 + b1 * f) / kb
            lo2 = kp * (s_lo - x1 + b1 * f) / kb
            if f > hi2:
                f2 = hi2
            elif f < lo2:
                f2 = lo2
            df = f2 - f
            if df != 0.0:
                n_sat[1] += 1
                for i in range(nm):
                    q[i] += g1[i] * bac[i] * df
                    qd[i] += g2[i] * bac[i] * df
                y += d_f * df
                xr += x_f * df
                f = f2
        e = y
        if has_m2:
            e += m2[n]
        if not (abs(e) <= elim):
            diverged = True
            n_done = n
            break
        # secondary-path identification (offline before n_on, online throughout)
        vn = 0.0
        if has_v:
            vn = v[n]
        if idmode > 0:
            pv = K.push(vb, pv, M, vn)
            if idmode == 2 or n < n_on:
                fid = e - K.dot_buf(sh, vb, pv, M)
                K.lms_update(sh, vb, pv, M, 1.0, -mu_id * fid / (eps + K.energy_buf(vb, pv, M)))
        # 4.-5. controller
        u = 0.0
        if form == 0:
            xn = 0.0
            for h in range(nh):
                xn += math.cos(harm[h] * phase[n])
            if has_m1:
                xn += m1[0, n]
            px = K.push(xb, px, lx, xn)
            pr = K.push(rb, pr, L, K.dot_buf(sh, xb, px, M))
            if n >= n_on:
                u = K.dot_buf(w, xb, px, L)
                g = mu
                if normalized:
                    g = mu / (eps + K.energy_buf(rb, pr, L))
                K.lms_update(w, rb, pr, L, leak, g * e)
        elif form == 1:
            nrm = 0.0
            if shmode == 1:
                pc -= 1
                if pc < 0:
                    pc = M - 1
            for h in range(nh):
                ph = harm[h] * phase[n]
                cn = math.cos(ph)
                sn = math.sin(ph)
                if has_m1:
                    cn += m1[2 * h, n]
                    sn += m1[2 * h + 1, n]
                u += w[h] * cn + w[nh + h] * sn
                if shmode == 0:
                    gk = h * N + n if g_ps else h
                    rc[h] = g_re[gk] * cn - g_im[gk] * sn
                    rs[h] = g_im[gk] * cn + g_re[gk] * sn
                else:
                    cb[2 * h, pc] = cn
                    cb[2 * h, pc + M] = cn
                    cb[2 * h + 1, pc] = sn
                    cb[2 * h + 1, pc + M] = sn
                    rc[h] = K.dot_buf(sh, cb[2 * h], pc, M)
                    rs[h] = K.dot_buf(sh, cb[2 * h + 1], pc, M)
                nrm += rc[h] * rc[h] + rs[h] * rs[h]
            if n >= n_on:
                g = mu
                if normalized:
                    g = mu / (eps + nrm)
                ge = g * e
                for h in range(nh):
                    w[h] = leak * w[h] - ge * rc[h]
                    w[nh + h] = leak * w[nh + h] - ge * rs[h]
            else:
                u = 0.0
        if not (abs(u) <= ulim):
            diverged = True
            n_done = n
            break
        # 6. command (+ probe) into the delay line
        ring[slot] = u + vn
        # records
        lc[n // nb] += e * e
        if n % dec == 0:
            k = n // dec
            e_dec[k] = e
            f_dec[k] = f
            x_dec[k] = xr
        if n >= n_tail:
            k = n - n_tail
            tail_e[k] = e
            tail_f[k] = f
            tail_x[k] = xr
            tail_y[k] = y
    return lc, e_dec, f_dec, x_dec, tail_e, tail_f, tail_x, w, sh, n_done, diverged, tail_y, n_sat


def closed_loop_reference(P, dsc, te, phase, harm, g_re, g_im, shat0, w0, m1, m2, v, ip, fp):
    """Plain-Python reference of :func:`_closed_loop_kernel` (explicit histories, no buffers).

    Same arguments and returns; slow (tests use a few hundred samples)."""
    a11, a12, a21, a22, g1, g2, bte, bac, hq, hqd, cx = [np.array(r, dtype=float) for r in P[:11]]
    d_te, d_f, x_te, x_f = [float(x) for x in dsc[:4]]
    nte = int(dsc[4]) if len(dsc) > 4 else 0
    hte = [float(x) for x in dsc[5:5 + nte]]
    ngrid = int(dsc[5 + nte]) if len(dsc) > 5 + nte else 0     # run-up exact TE grid (see the kernel)
    u0, du = (float(dsc[6 + nte]), float(dsc[7 + nte])) if ngrid else (0.0, 0.0)
    form, L, norm, shmode, idmode, n_on, n_tail, dec, nb, dc, M = [int(x) for x in ip]
    mu, beta, eps, mu_id, fsat, elim, ulim = [float(x) for x in fp[:7]]
    kp, s_lo, s_hi = [float(x) for x in fp[7:10]] if len(fp) > 9 else (0.0, -math.inf, math.inf)
    vlim = s_lo > -math.inf or s_hi < math.inf
    b1 = sum(float(c) * float(g) * float(b) for c, g, b in zip(cx, g1, bac))
    per_sample = len(g_re) > len(harm)
    n_sat = np.zeros(2, dtype=np.int64)
    N, nh = len(te), len(harm)
    q = np.zeros(len(a11))
    qd = np.zeros(len(a11))
    w = np.array(w0, dtype=float)
    sh = np.array(shat0, dtype=float)
    utot = []          # u_tot history
    xs, rhat, vs = [], [], []
    cs = [[] for _ in range(nh)]
    ss = [[] for _ in range(nh)]
    lc = np.zeros(N // nb + 1)
    e_dec, f_dec, x_dec = np.zeros(N // dec + 1), np.zeros(N // dec + 1), np.zeros(N // dec + 1)
    nt = max(N - n_tail, 0)
    te_, tf_, tx_, ty_ = np.zeros(nt), np.zeros(nt), np.zeros(nt), np.zeros(nt)

    def hist(seq, length):
        return np.array([seq[-1 - k] if k < len(seq) else 0.0 for k in range(length)])

    for n in range(N):
        f0 = utot[n - dc] if n - dc >= 0 else 0.0
        f = min(max(f0, -fsat), fsat)
        n_sat[0] += f != f0
        if vlim:
            xr0 = x_te * te[n] + sum(float(c) * float(qq) for c, qq in zip(cx, q))
            lo, hi = kp * (s_lo - xr0) / (1.0 + kp * x_f), kp * (s_hi - xr0) / (1.0 + kp * x_f)
            f1 = lo if f < lo else (hi if f > hi else f)
            n_sat[1] += f1 != f
            f = f1
        y = d_te * te[n] + d_f * f + float(hq @ q + hqd @ qd)
        xr = x_te * te[n] + x_f * f + float(cx @ q)
        um = bte * te[n] + bac * f
        q, qd = a11 * q + a12 * qd + g1 * um, a21 * q + a22 * qd + g2 * um
        for h in range(nte):   # exact response to the continuous tonal TE (see exact_te_plant)
            c, s_ = math.cos(hte[h] * phase[n]), math.sin(hte[h] * phase[n])
            if ngrid:          # run-up: the tone gains at the instantaneous frequency
                rows = np.asarray(P[11 + 4 * h * ngrid:11 + 4 * (h + 1) * ngrid]).reshape(ngrid, 4, -1)
                gqr, gqi, gdr, gdi = lagrange_grid(rows, u0 + n * du)
            else:
                gqr, gqi, gdr, gdi = [np.asarray(P[11 + 4 * h + r]) for r in range(4)]
            q = q + gqr * c - gqi * s_
            qd = qd + gdr * c - gdi * s_
        if vlim:
            x1 = sum(float(c) * float(qq) for c, qq in zip(cx, q))
            hi2 = kp * (s_hi - x1 + b1 * f) / (1.0 + kp * b1)
            lo2 = kp * (s_lo - x1 + b1 * f) / (1.0 + kp * b1)
            f2 = hi2 if f > hi2 else (lo2 if f < lo2 else f)
            if f2 != f:
                n_sat[1] += 1
                q = q + g1 * bac * (f2 - f)
                qd = qd + g2 * bac * (f2 - f)
                y += d_f * (f2 - f)
                xr += x_f * (f2 - f)
                f = f2
        e = y + (m2[n] if len(m2) else 0.0)
        if not abs(e) <= elim:
            return lc, e_dec, f_dec, x_dec, te_, tf_, tx_, w, sh, n, True, ty_, n_sat
        vn = v[n] if len(v) else 0.0
        if idmode > 0:
            vs.append(vn)
            if idmode == 2 or n < n_on:
                vv = hist(vs, M)
                fid = e - float(sh @ vv)
                sh = sh + mu_id * fid * vv / (eps + float(vv @ vv))
        u = 0.0
        if form == 0:
            xn = sum(math.cos(harm[h] * phase[n]) for h in range(nh)) + (m1[0, n] if m1.shape[1] else 0.0)
            xs.append(xn)
            rhat.append(float(sh @ hist(xs, M)))
            if n >= n_on:
                u = float(w @ hist(xs, L))
                rv = hist(rhat, L)
                g = mu / (eps + float(rv @ rv)) if norm else mu
                w = (1 - mu * beta) * w - g * e * rv
        elif form == 1:
            cn = np.array([math.cos(harm[h] * phase[n]) for h in range(nh)])
            sn = np.array([math.sin(harm[h] * phase[n]) for h in range(nh)])
            if m1.shape[1]:
                cn = cn + m1[0::2, n]
                sn = sn + m1[1::2, n]
            u = float(w[:nh] @ cn + w[nh:] @ sn)
            if shmode == 0:
                gr = np.asarray(g_re).reshape(nh, -1)[:, n] if per_sample else g_re
                gi = np.asarray(g_im).reshape(nh, -1)[:, n] if per_sample else g_im
                rcv = gr * cn - gi * sn
                rsv = gi * cn + gr * sn
            else:
                rcv, rsv = np.zeros(nh), np.zeros(nh)
                for h in range(nh):
                    cs[h].append(cn[h])
                    ss[h].append(sn[h])
                    rcv[h] = float(sh @ hist(cs[h], M))
                    rsv[h] = float(sh @ hist(ss[h], M))
            if n >= n_on:
                g = mu / (eps + float(rcv @ rcv + rsv @ rsv)) if norm else mu
                w = np.concatenate([(1 - mu * beta) * w[:nh] - g * e * rcv, (1 - mu * beta) * w[nh:] - g * e * rsv])
            else:
                u = 0.0
        if not abs(u) <= ulim:
            return lc, e_dec, f_dec, x_dec, te_, tf_, tx_, w, sh, n, True, ty_, n_sat
        utot.append(u + vn)
        lc[n // nb] += e * e
        if n % dec == 0:
            e_dec[n // dec], f_dec[n // dec], x_dec[n // dec] = e, f, xr
        if n >= n_tail:
            te_[n - n_tail], tf_[n - n_tail], tx_[n - n_tail], ty_[n - n_tail] = e, f, xr, y
    return lc, e_dec, f_dec, x_dec, te_, tf_, tx_, w, sh, N, False, ty_, n_sat


# ----------------------------------------------------------------------------- plant plumbing

@dataclass(frozen=True)
class LoopPlant:
    """The arrays the kernel needs, for one (TE input, actuator input, error output, actuator output)."""

    P: np.ndarray
    dsc: np.ndarray
    fs_hz: float
    te_index: int
    act_index: int
    err_index: int
    xr_index: int
    n_modes: int


# ----------------------------------------------------------------------------- exact TE in a run-up

TE_GAIN_TOL = 1e-10   # interpolation error bound of the run-up TE gains, relative to T^2/2 (G_q), T (G_qd)


def te_gain_step_hz(fs_hz: float, h_max: float, tol: float = TE_GAIN_TOL) -> float:
    """Largest mesh-frequency step [Hz] of the run-up TE gain grid for a given error bound.

    The one-sample tone gain G(nu) = int_0^T e^{A_c (T - s)} B e^{j nu s} ds of a mode
    (:func:`plant.discrete.sinusoid_input_gains`) is an ENTIRE function of nu: the resonance sits in the
    state recursion A_d, not in the gain (the 1/det of the closed form cancels against
    e^{j nu T} - A_d), so it varies on the scale 1/T whatever the damping: the grid need not resolve
    the half-power width 2 zeta omega. Its derivatives are bounded by |G^(k)| <= T^k I with
    I = int_0^T |e^{A_c s} B| ds <= T^2/2 (q row: |e^{-zeta w s} sin(w_d s)/w_d| <= s) and
    <= T/sqrt(1 - zeta^2) (q' row; <= T for zeta >= 1). Cubic Lagrange interpolation on a uniform grid
    of step dnu (4 nodes around the point) errs by at most (3/128) (dnu T)^4 max|G^(4)|
    (the node polynomial |(x+1) x (x-1) (x-2)| <= 9/16 on [0, 1], divided by 4!), so
        |G_interp - G| <= (3/128) (dnu T)^4 I.
    A mesh step df serves tone h at dnu = 2 pi h df; the step returned makes (3/128)(2 pi h_max df T)^4
    = ``tol`` (1e-10: df = 25.7 Hz / h_max at fs = 20 kHz). For nu T, w T << 1 the bound is relative:
    |G_q| ~ T^2/2, |G_qd| ~ T; modes far above fs have smaller gains, so there it is an absolute bound.
    Measured on the 75-mode c4 rotor (modes to 346 kHz), random frequencies, tones 1..3: the error is
    0.2 of the bound (the 4th derivative is ~ T^4 I/5), and the TE -> housing tone response built
    from the interpolated gains (the step for h_max = 3, 8.6 Hz) is within 3e-11 (tone 1) and 2e-9
    (tone 3, up to 9 kHz) of the exact one."""
    return (128.0 * tol / 3.0) ** 0.25 * fs_hz / (2.0 * math.pi * h_max)


def te_gain_error_bound(dp: DiscreteModalPlant, harmonic: float, step_hz: float) -> tuple:
    """Per-mode bounds (q row, q' row) on the interpolation error of the run-up TE gains of one tone
    order on a mesh-frequency grid of step ``step_hz`` (see :func:`te_gain_step_hz`), per unit modal
    force [the units of G_q, G_qd]."""
    T = dp.dt_s
    c = (3.0 / 128.0) * (2.0 * math.pi * float(harmonic) * step_hz * T) ** 4
    z = np.asarray(dp.zeta, dtype=float)
    kq = np.where(z < 1.0, 1.0 / np.sqrt(np.maximum(1.0 - z * z, 1e-300)), 1.0)
    return c * T * T / 2.0 * np.ones_like(z), c * T * kq


def te_gain_table(dp: DiscreteModalPlant, harmonics, f_lo_hz: float, step_hz: float, n_grid: int):
    """Exact tone gains (G_q, G_qd), complex (H, n_grid, n_modes), at nu = 2 pi h f_k, f_k = f_lo +
    (k - 1) step [Hz] (node 1 is f_lo: the grid position of f is u = 1 + (f - f_lo)/step)."""
    from plant.discrete import sinusoid_input_gains

    gq = np.empty((len(harmonics), n_grid, dp.n_modes), complex)
    gqd = np.empty_like(gq)
    for a, h in enumerate(harmonics):
        for k in range(n_grid):
            gq[a, k], gqd[a, k] = sinusoid_input_gains(dp, h * (2 * np.pi * (f_lo_hz + (k - 1) * step_hz)))
    return gq, gqd


def lagrange_grid(table: np.ndarray, u: float):
    """Cubic Lagrange interpolation of ``table`` (n_grid, ...) at the grid position u (node k at u = k),
    from the 4 nodes k0 .. k0 + 3 around it (k0 = floor(u) - 1, clipped to the table): the kernel's
    formula, in the same order of operations."""
    n = table.shape[0]
    k0 = min(max(int(math.floor(u)) - 1, 0), n - 4)
    x = u - (k0 + 1)
    wa = -x * (x - 1.0) * (x - 2.0) / 6.0
    wb = (x + 1.0) * (x - 1.0) * (x - 2.0) / 2.0
    wc = -(x + 1.0) * x * (x - 2.0) / 2.0
    wd = (x + 1.0) * x * (x - 1.0) / 6.0
    return wa * table[k0] + wb * table[k0 + 1] + wc * table[k0 + 2] + wd * table[k0 + 3]


def exact_te_plant(lp: LoopPlant, dp: DiscreteModalPlant, exc: MeshExcitation, runup: bool | None = None):
    """(P, dsc) of the loop with the TE entered exactly as a continuous sum of tones.

    The ZOH gains stay for the actuator (a DAC holds its command); the TE is a physical continuous
    signal, so its modal increment over each sample is Re(sum_h G(h w_m) E_h e^{j h phi_m(n)}) with the
    exact gains of :func:`plant.discrete.sinusoid_input_gains`, and P's ZOH TE row b_te is zeroed.

    * Constant speed: the rows 11 + 4h .. 14 + 4h of P hold Re/Im of G_q E_h b_te and G_qd E_h b_te;
      dsc[4] is the number of tones and dsc[5:] their orders.
    * Run-up (varying speed, or ``runup=True``): the same gains at the instantaneous frequency
      h f_m(n), G(2 pi h f_m(n)) E_h b_te e^{j h phi(n)} with phi(n) = teeth * shaft phase (the integral
      of the instantaneous frequency). The gains are tabulated on a uniform grid of mesh frequencies
      covering the ramp (step <= :func:`te_gain_step_hz`, at least 4 nodes: f_lo - step .. f_hi + step)
      and interpolated per sample by cubic Lagrange (:func:`lagrange_grid`); error <= (3/128)
      (2 pi h step T)^4 T^2/2 (G_q), ... T/sqrt(1-zeta^2) (G_qd), i.e. <= 1e-10 relative
      (:func:`te_gain_error_bound`). Over a sample the tone is taken at the frequency of the sample's
      start; the chirp within the sample adds a relative error <= h |d w_m/dt| T^2/2 (4e-7 for 250 ->
      350 Hz in 2 s). P holds 4 rows per tone and node, 11 + 4 (h n_grid + k) + (0..3), and dsc[5 + n_te:]
      = (n_grid, u0, du): the grid position u(n) = u0 + n du of the mesh frequency, which must be linear
      in n (mesh_excitation's linear ramp; anything else raises InputError).
      Memory per run (independent of the run length): 8 (11 + 4 n_te n_grid) n_modes bytes for P, e.g.
      4 nodes for a 0.001 % ramp: 8 * 27 * 75 = 16 200 bytes; 250 -> 350 Hz, one tone: 7 nodes, 23 400 bytes
      (constant speed: 8 (11 + 4 n_te) n_modes, 9 000 bytes for one tone).
    """
    from plant.discrete import sinusoid_input_gains

    runup = (not exc.constant_speed) if runup is None else bool(runup)
    if runup:
        return _exact_te_plant_runup(lp, dp, exc)

    wm = 2 * np.pi * float(exc.mesh_hz[0])
    bte = lp.P[6]
    rows = [lp.P[:6], np.zeros((1, lp.P.shape[1])), lp.P[7:11]]
    for h, a, ph in zip(exc.harmonics, exc.te_amp_m, exc.te_phase_rad):
        gq, gqd = sinusoid_input_gains(dp, h * wm)
        E = a * np.exp(1j * ph) * bte
        rows.append(np.vstack([(gq * E).real, (gq * E).imag, (gqd * E).real, (gqd * E).imag]))
    P = np.ascontiguousarray(np.vstack(rows))
    dsc = np.concatenate([lp.dsc[:4], [float(len(exc.harmonics))], np.asarray(exc.harmonics, dtype=float)])
    return P, dsc


def _exact_te_plant_runup(lp: LoopPlant, dp: DiscreteModalPlant, exc: MeshExcitation):
    """The run-up layout of :func:`exact_te_plant` (gain table + grid position)."""
    fm = np.asarray(exc.mesh_hz, dtype=float)
    N = fm.shape[0]
    f_a, f_b = float(fm[0]), float(fm[-1])
    slope = (f_b - f_a) / (N - 1) if N > 1 else 0.0
    dev = float(np.max(np.abs(fm - (f_a + slope * np.arange(N))))) if N else 0.0
    if not dev <= 1e-9 * max(float(np.max(np.abs(fm))), 1e-300):
        raise InputError(f"exc.mesh_hz must ramp linearly for the exact run-up TE (deviation {dev:.3g} Hz)")
    f_lo, f_hi = min(f_a, f_b), max(f_a, f_b)
    harm = np.asarray(exc.harmonics, dtype=float)
    step = te_gain_step_hz(dp.fs_hz, float(np.max(harm)))
    n_int = max(int(math.ceil((f_hi - f_lo) / step)), 1)
    if f_hi > f_lo:
        step = (f_hi - f_lo) / n_int           # nodes 1 .. n_int + 1 span the ramp exactly
    n_grid = n_int + 3
    gq, gqd = te_gain_table(dp, harm, f_lo, step, n_grid)
    bte = lp.P[6]
    rows = [lp.P[:6], np.zeros((1, lp.P.shape[1])), lp.P[7:11]]
    for a, (amp, ph) in enumerate(zip(exc.te_amp_m, exc.te_phase_rad)):
        E = amp * np.exp(1j * ph) * bte
        for k in range(n_grid):
            q_, d_ = gq[a, k] * E, gqd[a, k] * E
            rows.append(np.vstack([q_.real, q_.imag, d_.real, d_.imag]))
    P = np.ascontiguousarray(np.vstack(rows))
    u0 = 1.0 + (f_a - f_lo) / step
    dsc = np.concatenate([lp.dsc[:4], [float(len(harm))], harm, [float(n_grid), u0, slope / step]])
    return P, dsc


def loop_plant(dp: DiscreteModalPlant, te_input="te", actuator_input=None, error_output="housing",
               actuator_output="actuator") -> LoopPlant:
    """Select the inputs/outputs of a discrete plant for the loop (actuator_input None = the input
    that is not ``te_input``)."""
    try:
        ti = dp.index_in(te_input)
        if actuator_input is None:
            others = [i for i in range(dp.n_in) if i != ti]
            if not others:
                raise ValueError("the plant has no actuator input besides the TE input")
            ai = others[0]
        else:
            ai = dp.index_in(actuator_input)
        ei = dp.index_out(error_output)
        xi = dp.index_out(actuator_output)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    P = np.ascontiguousarray(np.vstack([dp.a11, dp.a12, dp.a21, dp.a22, dp.g1, dp.g2, dp.b_in[ti], dp.b_in[ai],
                                        dp.c_acc_q[ei], dp.c_acc_qd[ei], dp.c_disp[xi]]))
    dsc = np.array([dp.d_acc[ei, ti], dp.d_acc[ei, ai], dp.d_disp[xi, ti], dp.d_disp[xi, ai]], dtype=float)
    return LoopPlant(P=P, dsc=dsc, fs_hz=dp.fs_hz, te_index=ti, act_index=ai, err_index=ei, xr_index=xi,
                     n_modes=dp.n_modes)


def secondary_path(dp: DiscreteModalPlant, f_hz, delay_samples: int = 1, actuator_input=None,
                   error_output="housing", te_input="te") -> np.ndarray:
    """S(e^{jwT}) = e^{-j w T D_c} H_acc,d from the actuator command to the error [m/s^2 per N]."""
    lp = loop_plant(dp, te_input, actuator_input, error_output)
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    h = dp.frequency_response(f, "acc")[:, lp.err_index, lp.act_index]
    return h * np.exp(-2j * np.pi * f / dp.fs_hz * delay_samples)


def primary_path(dp: DiscreteModalPlant, f_hz, error_output="housing", te_input="te") -> np.ndarray:
    """H_hTE: sampled housing acceleration per metre of TE [m/s^2 / m]. The TE is a continuous tone (not
    held), so this is the exact tone response (:func:`plant.discrete.tone_response`), which the loop
    reproduces at constant speed and, at the instantaneous frequency, during a run-up (see
    :func:`exact_te_plant`)."""
    from plant.discrete import tone_response

    ti, ei = dp.index_in(te_input), dp.index_out(error_output)
    return tone_response(dp, np.atleast_1d(f_hz), "acc")[:, ei, ti]


def impulse_response(lp: LoopPlant, n_taps: int, delay_samples: int = 1) -> np.ndarray:
    """Impulse response of S = z^{-D_c} H_acc (command -> error), n_taps samples [m/s^2 per N]."""
    a11, a12, a21, a22, g1, g2, _, bac, hq, hqd, _ = lp.P
    h = np.zeros(n_taps)
    q = g1 * bac
    qd = g2 * bac
    for k in range(n_taps - delay_samples):
        if k == 0:
            h[delay_samples] = lp.dsc[1]
            continue
        h[delay_samples + k] = hq @ q + hqd @ qd
        q, qd = a11 * q + a12 * qd, a21 * q + a22 * qd
    return h


# ----------------------------------------------------------------------------- stability

@dataclass(frozen=True)
class StabilityBound:
    """mu_max and the default mu for one controller on one plant (see :func:`stability_bound`).

    ``mu_max`` is the bound used (``method``); ``mu_max_phasor`` the phasor-rule value beside it."""

    mu_max: float
    mu_default: float
    mu_max_phasor: float
    method: str
    a_max: tuple
    delay_samples: int
    effective_delay_samples: tuple
    phase_error_deg: tuple
    rule: str


def _group_delay_samples(dp, f_hz, lp: LoopPlant) -> np.ndarray:
    df = 1e-3 * np.maximum(f_hz, 1.0)
    h1 = dp.frequency_response(f_hz - df, "acc")[:, lp.err_index, lp.act_index]
    h2 = dp.frequency_response(f_hz + df, "acc")[:, lp.err_index, lp.act_index]
    dphi = np.angle(h2 / h1)
    return -dphi / (2 * np.pi * 2 * df) * dp.fs_hz


def narrowband_loop_matrix(lp: LoopPlant, omegas_rad, shat_gains, mu: float, delay_samples: int = 1) -> np.ndarray:
    """State matrix of the closed loop "plant + delay + real two-weight narrowband FxLMS".

    With a tonal reference the two-weight controller is exactly the LTI filter (adaptive notch)
    G(z) = U/E = -mu [Re(conj(Shat) p) z - Re(Shat)] / (z^2 - 2 cos(w) z + 1), p = e^{jw}, per
    harmonic; so the loop is LTI and stable iff this matrix has spectral radius < 1.
    Plant modes that the error cannot see (rigid modes in acceleration) or the actuator cannot
    drive are left out (they do not take part in the loop)."""
    a11, a12, a21, a22, g1, g2, _, bac, hq, hqd, _ = lp.P
    keep = ((hq != 0) | (hqd != 0)) & (bac != 0)
    n = int(keep.sum())
    D = int(delay_samples)
    om = np.atleast_1d(omegas_rad)
    shg = np.atleast_1d(np.asarray(shat_gains, dtype=complex))
    nh = len(om)
    ns = 2 * n + D + 2 * nh
    A = np.zeros((ns, ns))
    idx = np.arange(n)
    A[idx, idx] = a11[keep]
    A[idx, n + idx] = a12[keep]
    A[n + idx, idx] = a21[keep]
    A[n + idx, n + idx] = a22[keep]
    iz = 2 * n  # delay line z_1..z_D; f = z_D
    A[idx, iz + D - 1] = g1[keep] * bac[keep]
    A[n + idx, iz + D - 1] = g2[keep] * bac[keep]
    for k in range(1, D):
        A[iz + k, iz + k - 1] = 1.0
    C = np.concatenate([hq[keep], hqd[keep]])
    dfe = lp.dsc[1]
    ig = iz + D
    for h in range(nh):
        p = np.exp(1j * om[h])
        b1 = -mu * np.real(np.conj(shg[h]) * p)
        b0 = mu * np.real(shg[h])
        r = ig + 2 * h
        # xi(n+1) = [[2cos w, -1], [1, 0]] xi + [1, 0] e(n),  e = C x + dfe f
        A[r, r] = 2 * np.cos(om[h])
        A[r, r + 1] = -1.0
        A[r + 1, r] = 1.0
        A[r, :2 * n] += C
        A[r, iz + D - 1] += dfe
        # u(n) = sum_h b1 xi1 + b0 xi2 -> z_1(n+1)
        A[iz, r] = b1
        A[iz, r + 1] = b0
    return A


def _spectral_radius(A) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def exact_mu_max_narrowband(lp: LoopPlant, omegas_rad, shat_gains, delay_samples: int = 1,
                            mu_guess: float = 1.0) -> float:
    """Largest mu of the real two-weight form for which :func:`narrowband_loop_matrix` is stable,
    exact (0 if no mu > 0 is stable, e.g. model phase error beyond 90 deg; inf if every mu is):
    the first mu at which a closed-loop root crosses the unit circle, from the crossing condition on
    z = e^{j theta} (:func:`controllers.stability.narrowband_mu_max`; no dense eigenvalues).
    ``mu_guess`` is ignored (kept for callers of the former bisection)."""
    from controllers.stability import StabilityInputError, narrowband_mu_max

    a11, a12, a21, a22, g1, g2, _, bac, hq, hqd, _ = lp.P[:11]
    try:
        return narrowband_mu_max(a11, a12, a21, a22, g1, g2, bac, hq, hqd, float(lp.dsc[1]), int(delay_samples),
                                 omegas_rad, shat_gains)
    except StabilityInputError as exc:
        raise InputError(str(exc)) from exc


def stability_bound(dp: DiscreteModalPlant, config: FxLMSConfig, mesh_hz: float, delay_samples: int = 1,
                    shat_gains=None, lp: LoopPlant | None = None, method: str = "exact",
                    ref_noise_power: float = 0.0) -> StabilityBound:
    """Step-size bound from the plant's secondary path at the controlled harmonics.

    * ``method="phasor"`` (fxlms.md result 3): a = mu |S||Shat| A^2 < a_max(D, phi),
      a_max(D, 0) = 2 sin(pi/(2(2D+1))), phi = arg S - arg Shat, D = D_c + the plant's group delay at
      the line (rounded; a resonance's slow envelope acts as delay). The real two-weight form adapts at
      half the phasor rate (reference mean square 1/2): mu_max = 2 a_max/(|S||Shat|). This treats S as
      a gain plus delay; on a resonant plant it can be an order of magnitude optimistic.
    * ``method="exact"`` (default): the two-weight form with a tonal reference is exactly an LTI notch
      filter, so the loop's poles on the full discrete plant give mu_max (see
      :func:`narrowband_loop_matrix`). Valid for any phase error.
    * FIR form (a stated conservative bound): with a tonal reference, L taps act like the two-weight
      form with mu_nb = mu L/2 (exact when L w/pi is an integer); we take half of that:
      mu_max_fir = 0.5 (2/L) mu_max_nb, and also at most the LMS bound 2/trR_hat,
      trR_hat = L (sum_h |Shat_h|^2/2 + m1 power ||shat||^2).
    * normalised: the same bound on mu_bar = mu (eps + ||r_hat||^2).
    Default mu = ``config.mu_fraction`` * mu_max.
    """
    lp = lp or loop_plant(dp)
    if method not in ("exact", "phasor"):
        raise InputError(f"method must be 'exact' or 'phasor', got {method!r}")
    harm = np.asarray(config.harmonics, dtype=float)
    f = harm * float(mesh_hz)
    om = 2 * np.pi * f / dp.fs_hz
    s = dp.frequency_response(f, "acc")[:, lp.err_index, lp.act_index] * np.exp(-1j * om * delay_samples)
    sh = s * config.model.perturbation * np.exp(-1j * om * config.model.extra_delay) \
        if shat_gains is None else np.asarray(shat_gains, dtype=complex)
    gd = np.maximum(0, np.round(_group_delay_samples(dp, f, lp))).astype(int)
    d_eff = delay_samples + gd
    phi = np.angle(s / sh)
    a_max = np.array([phasor_a_max(int(d), float(p)) for d, p in zip(d_eff, phi)])
    if np.any(a_max <= 0):
        bad = np.rad2deg(phi[a_max <= 0])
        raise StabilityError(f"model phase error {bad[0]:.1f} deg at harmonic {int(harm[a_max <= 0][0])}: "
                             "|phi| >= 90 deg diverges at any mu")
    mu_nb_phasor = float(np.min(2.0 * a_max / (np.abs(s) * np.abs(sh))))
    if method == "exact":
        mu_nb = exact_mu_max_narrowband(lp, om, sh, delay_samples, mu_guess=mu_nb_phasor)
        if mu_nb <= 0:
            raise StabilityError("no mu > 0 keeps the loop stable (model phase error too large)")
    else:
        mu_nb = mu_nb_phasor
    if config.form == "narrowband":
        mu_max, mu_ph = mu_nb, mu_nb_phasor
        norm = np.sum(np.abs(sh) ** 2)
        rule = f"narrowband, {method}: " + ("closed-loop poles of the LTI notch-filter equivalent"
                                             if method == "exact" else "mu_max = 2 a_max(D_eff, phi)/(|S||Shat|)")
    else:
        tr = config.taps * (np.sum(np.abs(sh) ** 2) / 2.0 + ref_noise_power * np.sum(np.abs(sh) ** 2))
        mu_max = min(0.5 * 2.0 / config.taps * mu_nb, 2.0 / tr)
        mu_ph = min(0.5 * 2.0 / config.taps * mu_nb_phasor, 2.0 / tr)
        norm = tr
        rule = f"fir, {method}: mu_max = min(0.5 (2/L) mu_max_nb, 2/trR_hat) (conservative)"
    if config.normalized:
        mu_max *= config.eps + norm
        mu_ph *= config.eps + norm
        rule += "; normalised: on mu_bar"
    return StabilityBound(mu_max=float(mu_max), mu_default=config.mu_fraction * float(mu_max),
                          mu_max_phasor=float(mu_ph), method=method, a_max=tuple(a_max.tolist()),
                          delay_samples=int(delay_samples), effective_delay_samples=tuple(int(x) for x in d_eff),
                          phase_error_deg=tuple(np.rad2deg(phi).tolist()), rule=rule)


# ----------------------------------------------------------------------------- result & metrics

@dataclass
class ClosedLoopResult:
    """Outcome of one closed-loop run. Levels are peak amplitudes in dB re 1 m/s^2 from a
    single-bin DFT over an integer number of mesh periods of the steady tail of the PHYSICAL housing
    acceleration (``tail_e``; the measured error with sensor noise is ``tail_e_measured``: at the line
    the adaptive notch drives the measured error below the noise, so the physical residual sits at
    the noise floor). ``e_dec`` and the learning curve are the measured error. ``converged_s`` and the
    verdict come from the controlled lines' envelopes (``line_t_s``, ``line_db``; CONVERGENCE_RULE)."""

    fs_hz: float
    delay_samples: int
    duration_s: float
    mesh_hz: float
    harmonics: tuple
    form: str
    model: str
    mu: float
    mu_max: float | None
    diverged: bool
    diverged_at_s: float | None
    verdict: str
    uncontrolled_db: list
    residual_db: list
    attenuation_db: list
    rms_uncontrolled_m_s2: float
    rms_residual_m_s2: float
    converged_s: float | None           # max over the controlled lines of converged_s_per_harmonic (None if any is)
    force_amp_n: list
    force_phase_rad: list
    force_peak_n: float
    stroke_m: float
    stroke_amp_m: list
    xr_amp_m: list
    xr_phase_rad: list
    saturated: bool
    control_on_s: float
    force_clamped_samples: int = 0      # samples at which the force limit changed the command
    voltage_clamped_samples: int = 0    # samples at which the stack-voltage window changed it
    saturation: list = field(default_factory=list)   # which limits bit: "force", "voltage"
    model_tracking: str = "constant speed"            # run-up model: "instantaneous" or "final"
    mesh_hz_start: float | None = None                # first mesh frequency [Hz] (run-up: != mesh_hz)
    converged_s_per_harmonic: list = field(default_factory=list)   # [s] from control on, None = not converged
    convergence_rule: str = ""                        # how converged_s was decided (see _line_convergence)
    not_converged_why: list = field(default_factory=list)   # per harmonic: None or the reason
    saturated_at_end: list = field(default_factory=list)    # limits that still clamp in the final segment
    residual_before_stop_db: list | None = None       # diverged: line levels of the samples before the stop
    line_floor_db: list = field(default_factory=list) # expected noise level of one envelope window per line
    residual_floor: str = ""                          # "sensor noise" or "numerical (no sensor noise)"
    residual_floor_db: list = field(default_factory=list)   # predicted noise floor of residual_db (same window)
    # histories
    t_dec_s: np.ndarray = field(repr=False, default=None)
    e_dec: np.ndarray = field(repr=False, default=None)
    f_dec: np.ndarray = field(repr=False, default=None)
    x_dec: np.ndarray = field(repr=False, default=None)
    lc_t_s: np.ndarray = field(repr=False, default=None)
    lc_db: np.ndarray = field(repr=False, default=None)
    tail_t_s: np.ndarray = field(repr=False, default=None)
    tail_e: np.ndarray = field(repr=False, default=None)
    tail_f: np.ndarray = field(repr=False, default=None)
    tail_x: np.ndarray = field(repr=False, default=None)
    tail_phase_rad: np.ndarray = field(repr=False, default=None)
    tail_e_uncontrolled: np.ndarray = field(repr=False, default=None)
    tail_e_measured: np.ndarray = field(repr=False, default=None)
    tail_e_uncontrolled_measured: np.ndarray = field(repr=False, default=None)   # + the same sensor noise
    lc_db_uncontrolled: np.ndarray = field(repr=False, default=None)   # uncontrolled learning curve, same noise
    line_t_s: np.ndarray = field(repr=False, default=None)     # envelope window centres [s]
    line_db: np.ndarray = field(repr=False, default=None)      # (H, K) physical line level per window [dB re 1 m/s^2]
    weights: np.ndarray = field(repr=False, default=None)
    shat: np.ndarray = field(repr=False, default=None)

    def metrics(self) -> dict:
        """The scalar/list fields (JSON-friendly)."""
        return {k: v for k, v in asdict(self).items() if not isinstance(v, np.ndarray)}

    def histories(self) -> dict:
        return {k: v for k, v in asdict(self).items() if isinstance(v, np.ndarray)}


def _tail_window(n_tail_avail: int, fs_hz: float, mesh_hz: float) -> int:
    """Length (samples) <= n_tail_avail closest to an integer number of mesh periods."""
    per = fs_hz / mesh_hz
    kmax = int(n_tail_avail // per)
    if kmax < 1:
        return n_tail_avail
    best, best_err = int(round(kmax * per)), 1e9
    for k in range(kmax, max(kmax - 50, 0), -1):
        nw = int(round(k * per))
        if nw > n_tail_avail:
            continue
        err = abs(nw - k * per)
        if err < best_err - 1e-12:
            best, best_err = nw, err
        if err < 1e-9:
            break
    return best


def line_amplitudes(x: np.ndarray, phase: np.ndarray, harmonics) -> np.ndarray:
    """Complex amplitude X_h = (2/N) sum x(n) e^{-j h phi(n)} (x ~ Re(X_h e^{j h phi}))."""
    h = np.asarray(harmonics, dtype=float)[:, None]
    return 2.0 / x.shape[0] * (np.exp(-1j * h * phase[None, :]) @ x)


def _db(a):
    return 20.0 * np.log10(np.maximum(np.abs(a), 1e-300))


CONV_TOL_DB = 1.0        # a converged line stays within this of its final level
FLOOR_MARGIN_DB = 10.0   # one DFT bin of noise exceeds its mean by 10 dB with probability e^-10
AT_FLOOR_DB = 3.0        # a final level within 3 dB of the expected noise level is "at the floor"
RESOLUTION_DB = 100.0    # noise-free: a line 100 dB below its uncontrolled level counts as settled
CONVERGENCE_RULE = (
    "per controlled line: the physical housing line amplitude over consecutive windows of whole mesh periods "
    f"(single-bin DFT of the decimated record); converged at the first window centre after which every window "
    f"stays within {CONV_TOL_DB:g} dB of the final level (power mean of the last 10 % of the windows, >= 3), or, "
    f"when the line is at the floor (its final level, or its residual over the steady tail, within "
    f"{AT_FLOOR_DB:g} dB of the predicted noise floor of that window, or below it; without noise: its final level "
    f"{RESOLUTION_DB:g} dB below the uncontrolled line), below the expected noise level of one window + "
    f"{FLOOR_MARGIN_DB:g} dB "
    f"(resp. {RESOLUTION_DB:g} dB below the uncontrolled line); the settled stretch must cover the final 20 % of "
    f"the run, over which a line not at its floor may not drift (linear trend) by more than {CONV_TOL_DB:g} dB; "
    f"and only if the line attenuation exceeds {CONV_TOL_DB:g} dB and no "
    "actuator limit clamps in the final 10 % of the run")


def _check_controlled_lines(exc: MeshExcitation, harmonics, fs_hz: float) -> None:
    """Refuse a controlled harmonic that carries no disturbance: zero TE there, or at/above fs/2."""
    te = {int(h): float(a) for h, a in zip(exc.harmonics, exc.te_amp_m)}
    f_top = float(np.max(exc.mesh_hz))
    for h in harmonics:
        h = int(h)
        if h * f_top >= fs_hz / 2:
            raise InputError(f"harmonic {h}: {h} x mesh = {h * f_top:.6g} Hz is at or above fs/2 = {fs_hz / 2:.6g} Hz; "
                             "the sampled loop cannot see that line (lower --harmonics or --mesh-hz)")
        if te.get(h, 0.0) == 0.0:
            raise InputError(f"harmonic {h}: the transmission error has no component there (time.te_harmonics_m "
                             f"gives {te.get(h, 0.0):g} m), so the line carries no disturbance to control; "
                             "control only harmonics the TE excites")


def line_envelope(x: np.ndarray, phase: np.ndarray, harmonics, periods: int):
    """Complex line amplitudes of ``x`` over consecutive windows of ``periods`` whole mesh periods.

    ``phase`` is the mesh phase at each sample of ``x`` (harmonic h at h * phase). Window m holds the
    samples whose phase lies in [2 pi periods m, 2 pi periods (m + 1)) from the first sample (a run-up's
    windows shrink with its period). Returns (start, stop) sample indices (K,) each and X (H, K),
    X_h = (2/n) sum x e^{-j h phase} over the window."""
    x = np.asarray(x, dtype=float)
    phase = np.asarray(phase, dtype=float)
    cyc = (phase - phase[0]) / (2 * np.pi * int(periods))
    n_win = int(np.floor(cyc[-1] + 1e-12)) if len(cyc) else 0
    if n_win < 1:
        return np.zeros(0, int), np.zeros(0, int), np.zeros((len(harmonics), 0), complex)
    b = np.searchsorted(cyc, np.arange(n_win + 1) - 1e-9)
    b[-1] = min(b[-1], len(x))
    start, stop = b[:-1], b[1:]
    keep = stop > start
    start, stop = start[keep], stop[keep]
    h = np.asarray(harmonics, dtype=float)[:, None]
    z = x[None, :] * np.exp(-1j * h * phase[None, :])
    X = np.add.reduceat(z, start, axis=1)
    # reduceat sums to the next start; the last window ends at stop[-1], not at len(x)
    X[:, -1] = z[:, start[-1]:stop[-1]].sum(axis=1)
    return start, stop, 2.0 * X / (stop - start)[None, :]


def _line_convergence(t_c, lvl_db, floor_db, unc_db, att_db, t_on: float, clamped_at_end: list,
                      tol_db: float = CONV_TOL_DB, final_frac: float = 0.1, settle_db=None, at_floor=None):
    """Per line: (converged_s or None, None or the reason), by :data:`CONVERGENCE_RULE`.

    t_c (K,) window centres [s]; lvl_db (H, K) line level per window; floor_db (H,) the settled-at-floor
    test per line (final level <= floor_db: at the floor); settle_db (H,) the level below which a window
    then counts as settled (default floor_db); unc_db, att_db (H,); at_floor (H,) True marks a line at the
    floor whatever its final envelope level (its tail residual is)."""
    settle_db = floor_db if settle_db is None else settle_db
    t_c = np.asarray(t_c, dtype=float)
    lvl_db = np.atleast_2d(np.asarray(lvl_db, dtype=float))
    K = lvl_db.shape[1]
    out = []
    n_f = max(int(round(final_frac * K)), 3)
    for h in range(lvl_db.shape[0]):
        if clamped_at_end:
            out.append((None, f"held by the {' and '.join(clamped_at_end)} limit (it still clamps at the end)"))
            continue
        if not att_db[h] > tol_db:
            out.append((None, f"line attenuation {att_db[h]:.1f} dB (<= {tol_db:g} dB): nothing to converge to"))
            continue
        if K < 2 * n_f + 2:
            out.append((None, f"run too short for the envelope ({K} windows)"))
            continue
        lv = lvl_db[h]
        final = 10 * np.log10(np.mean(10 ** (lv[-n_f:] / 10)))
        on_floor = bool(final <= floor_db[h] or (at_floor is not None and at_floor[h]))
        settled = np.abs(lv - final) <= tol_db
        if on_floor:
            settled |= lv <= settle_db[h]
        bad = np.flatnonzero(~settled)
        first = 0 if len(bad) == 0 else int(bad[-1]) + 1
        drift = 0.0
        if not on_floor:   # a slow drift fits inside +-tol: the trend over the last 20 % must stay within tol too
            tt = t_c[-2 * n_f:]
            drift = abs(np.polyfit(tt - tt[0], lv[-2 * n_f:], 1)[0]) * (tt[-1] - tt[0])
        if first > K - 2 * n_f or drift > tol_db:
            out.append((None, f"still moving at the end (line level {final:.1f} dB; not within {tol_db:g} dB of it "
                              f"over the final 20 % of the run, or drifting {drift:.1f} dB over it)"))
            continue
        out.append((float(max(t_c[first] - t_on, 0.0)), None))
    return out


def _clamps_in(tail_f, tail_x, te_next, dsc, f_sat_n, vwin, n_from: int) -> list:
    """Which limits clamp at any sample from ``n_from`` of the tail (force, voltage), reconstructed from
    the recorded force and actuator displacement (the kernel's clamp conditions, to 1e-9)."""
    out = []
    f = np.asarray(tail_f[n_from:])
    if math.isfinite(f_sat_n) and len(f) and np.any(np.abs(f) >= f_sat_n * (1 - 1e-9)):
        out.append("force")
    kp, s_lo, s_hi = vwin
    if kp > 0 and len(f):
        x = np.asarray(tail_x[n_from:])
        # window on x_r(n) (start of the hold) and on the modal part of x_r(n+1) (end of the hold)
        x_next = np.empty_like(x)
        x_next[:-1] = x[1:] - dsc[2] * te_next[n_from + 1:n_from + len(x)] - dsc[3] * f[1:]
        x_next[-1] = x[-1]
        span = kp * max(abs(s_lo), abs(s_hi))
        hit = np.zeros(len(f), bool)
        for xx in (x, x_next):
            g = f + kp * xx
            hit |= (g >= kp * s_hi - 1e-9 * span) | (g <= kp * s_lo + 1e-9 * span)
        if np.any(hit):
            out.append("voltage")
    return out


def _line_verdict(res, lp, exc, phase, e_dec, m2, dec, n_on, harm, config, g_est, m1_rms, m2_rms, f_sat_n, vwin):
    """Per-harmonic convergence from the line envelopes of the physical housing acceleration (the
    recorded measured error minus the drawn sensor noise), the verdict, and the floor labels."""
    fs = res.fs_hz
    nh = len(harm)
    res.convergence_rule = CONVERGENCE_RULE
    res.residual_floor = "sensor noise" if m2_rms > 0 else "numerical (no sensor noise)"
    if m1_rms > 0:
        res.residual_floor = ("sensor and reference noise" if m2_rms > 0 else "reference noise")
    if res.diverged:
        res.converged_s, res.converged_s_per_harmonic = None, [None] * nh
        res.not_converged_why = ["diverged"] * nh
        res.line_t_s, res.line_db = np.zeros(0), np.zeros((nh, 0))
        res.verdict = (f"diverged at t = {res.diverged_at_s:.4f} s (the error or the command left the guard band); "
                       "no residual or attenuation figure")
        return
    n_dec = len(res.e_dec)
    idx = np.arange(n_dec) * dec
    y = np.asarray(e_dec[:n_dec], dtype=float) - (m2[idx] if len(m2) else 0.0)
    ph = phase[idx]
    f_mesh = res.mesh_hz
    T_w = min(max(res.duration_s / 200.0, 2e-3), 20e-3)
    periods = max(int(round(T_w * f_mesh)), 1, int(math.ceil(8 * dec * f_mesh / fs)))
    start, stop, X = line_envelope(y, ph, harm, periods)
    lvl = _db(X)
    t_c = (start + stop - 1) / 2.0 * dec / fs
    n_w = float(np.mean(stop - start)) if len(start) else 1.0
    # expected noise power of one window's bin of the physical line (per unit: (m/s^2)^2)
    floor_p = np.zeros(nh)
    tail_p = np.zeros(nh)
    exact_w = np.zeros(nh, bool)     # the per-window floor is the exact figure, not the white upper bound
    n_tw = _tail_window(len(res.tail_e), fs, f_mesh)
    if m2_rms > 0 or m1_rms > 0:
        exact = config.form == "narrowband" and exc.constant_speed and config.model.kind in ("exact", "perturbed")
        om = 2 * np.pi * harm * f_mesh / fs
        for h in range(nh):
            p = None
            if exact:
                try:
                    p = [0.0, 0.0]
                    # the window of the decimated record spans n_w dec samples; the loop's noise at the line is
                    # narrowband (the notch's bandwidth), so its bin is that of the full-rate record of that span
                    for j, (nn, st) in enumerate(((int(round(n_w * dec)), 1), (n_tw, 1))):
                        if m2_rms > 0:
                            p[j] += m2_rms ** 2 * line_noise_power(lp, om, g_est, res.mu, res.delay_samples, nn,
                                                                   "sensor", h, stride=st)
                        if m1_rms > 0:
                            p[j] += (m1_rms ** 2 * float(np.sum(np.asarray(res.weights) ** 2))
                                     * line_noise_power(lp, om, g_est, res.mu, res.delay_samples, nn, "command", h,
                                                        stride=st))
                    if not min(p) > 0:   # a Lyapunov solution too ill-conditioned to trust
                        p = None
                    else:
                        exact_w[h] = True
                except StabilityError:
                    p = None
            if p is None:   # the white bound: the sensor noise's bin (|T| <= 1 at the line), plus, with
                # reference noise, all the off-line power of the physical tail (S w m1 is broadband)
                pw = m2_rms ** 2
                if m1_rms > 0:
                    yt = np.asarray(res.tail_e) - sum(
                        (line_amplitudes(res.tail_e, res.tail_phase_rad, [k])[0]
                         * np.exp(1j * k * res.tail_phase_rad)).real for k in exc.harmonics)
                    pw += float(np.mean(yt ** 2))
                p = [4.0 * pw / n_w, 4.0 * pw / n_tw]
            floor_p[h], tail_p[h] = p
    unc = np.asarray(res.uncontrolled_db)
    floor_db = 10 * np.log10(np.maximum(floor_p, 1e-300))
    # an upper-bound window floor may not declare a line at the floor (a slow loop's noise is far below it)
    at_floor = np.maximum(np.where(exact_w, floor_db + AT_FLOOR_DB, -np.inf), unc - RESOLUTION_DB)
    settle = np.maximum(floor_db + FLOOR_MARGIN_DB, unc - RESOLUTION_DB)
    n_tail0 = int(round(res.tail_t_s[0] * fs)) if len(res.tail_t_s) else 0
    final_n = max(int(round(0.1 * res.duration_s * fs)), 1)
    n_from = max(len(res.tail_f) - final_n, 0)
    te = np.asarray(exc.te_m)
    te_next = te[n_tail0:] if n_tail0 < len(te) else np.zeros(len(res.tail_f))
    clamped = _clamps_in(res.tail_f, res.tail_x, te_next, lp.dsc, f_sat_n, vwin, n_from)
    res.saturated_at_end = clamped
    # at the floor: the reported residual within AT_FLOOR_DB of its predicted floor (same tail window); one
    # DFT bin of noise exceeds its mean by 3 dB with probability e^-2 = 14 %, so this errs on "above"
    res.residual_floor_db = [10 * math.log10(p) if p > 0 else None for p in tail_p]
    flag = [None if fl is None else bool(r_ <= fl + AT_FLOOR_DB)
            for r_, fl in zip(res.residual_db, res.residual_floor_db)]
    per = _line_convergence(t_c, lvl, at_floor, unc, res.attenuation_db, res.control_on_s, clamped,
                            settle_db=settle, at_floor=flag)
    res.converged_s_per_harmonic = [c for c, _ in per]
    res.not_converged_why = [w for _, w in per]
    res.converged_s = (max(res.converged_s_per_harmonic) if all(c is not None for c in res.converged_s_per_harmonic)
                       else None)
    res.line_t_s, res.line_db = t_c, lvl
    res.line_floor_db = [float(d) if p > 0 else None for d, p in zip(floor_db, floor_p)]
    hk = [int(h) for h in harm]
    if res.converged_s is not None:
        each = ", ".join(f"h{k} {c:.4f} s" for k, c in zip(hk, res.converged_s_per_harmonic)) if nh > 1 else ""
        res.verdict = (f"converged in {res.converged_s:.4f} s" + (f" ({each})" if each else "")
                       + f" (line within {CONV_TOL_DB:g} dB of its final level or at the {res.residual_floor} floor)")
    else:
        why = "; ".join(f"h{k}: {w}" if nh > 1 else w for k, w in zip(hk, res.not_converged_why) if w)
        res.verdict = f"not converged: {why}"


# ----------------------------------------------------------------------------- public runner

def _to_input_error(fn, *a, **k):
    try:
        return fn(*a, **k)
    except ControllerInputError as exc:
        if "bound" in str(exc):
            raise StabilityError(str(exc)) from exc
        raise InputError(str(exc)) from exc


def run_closed_loop(dp: DiscreteModalPlant, exc: MeshExcitation, config: FxLMSConfig, *,
                    actuator_input=None, error_output="housing", actuator_output="actuator",
                    te_input="te", delay_samples: int = 1, snr_ref_db: float = math.inf,
                    snr_err_db: float = math.inf, seed: int = 0, f_sat_n: float = math.inf,
                    v_window_v: tuple | None = None, k_p_n_per_m: float | None = None,
                    d33_m_per_v: float | None = None, track_model: bool = True,
                    tail_s: float | None = None, max_history: int = 20000, check_stability: bool = True,
                    bound_method: str = "exact", kernel=None) -> ClosedLoopResult:
    """Run the FxLMS loop on ``dp`` driven by ``exc`` (its TE and tachometer phase).

    * ``delay_samples`` (D_c >= 1): computational delay, part of the secondary path.
    * ``snr_ref_db``: reference SNR (tonal reference power / m1 power, per channel); ``snr_err_db``:
      uncontrolled disturbance power at the error sensor / m2 power; inf = no noise. Seeded by ``seed``.
    * ``f_sat_n``: actuator force saturation [N or N m] (inf = ideal actuator).
    * ``v_window_v`` (V_lo, V_hi) [V]: stack-voltage saturation (concepts with a piezo stack), with
      ``k_p_n_per_m`` and ``d33_m_per_v``: at each sample the force is clamped so that the stack
      voltage V = (F_r + K_p x_r)/(K_p d33) (gear_rotor.md section 9, x_r the total actuator-coordinate
      displacement of that sample) stays in [V_lo, V_hi]. V here is the dynamic part about the bias
      (the static load is not modelled), so a 0..v_max drive about a v_max/2 bias is (-v_max/2, v_max/2).
    * ``track_model``: for a run-up (varying mesh frequency) the exact/perturbed narrowband model
      follows the instantaneous mesh frequency (per-sample Shat(h f_m(n)), interpolated from a grid
      of 2001 frequencies over the ramp); False = the final frequency's gain throughout (the old
      behaviour, kept for comparison). At constant speed both are the same.
    * ``tail_s``: steady tail used for the metrics (default: the last 20 %, at least 0.05 s).
    * ``check_stability``: refuse a mu beyond :func:`stability_bound` (StabilityError naming it);
      ``bound_method``: "exact" (closed-loop poles) or "phasor" (fxlms.md result 3 rule).
    Returns :class:`ClosedLoopResult`; a run that blows up stops early with diverged=True and finite
    metrics (NaN-free; levels of a diverged run are those of the samples before it stopped).
    """
    _to_input_error(config.validate)
    if int(delay_samples) != delay_samples or delay_samples < 1:
        raise InputError(f"delay_samples must be an integer >= 1 (the computational delay), got {delay_samples}")
    for nm, v in (("snr_ref_db", snr_ref_db), ("snr_err_db", snr_err_db)):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            raise InputError(f"{nm} must be a number or inf, got {v}")
    if not (f_sat_n > 0):
        raise InputError(f"f_sat_n must be > 0 (inf = no saturation), got {f_sat_n}")
    if v_window_v is not None:
        vw = tuple(float(x) for x in v_window_v)
        if len(vw) != 2 or any(math.isnan(x) for x in vw) or not vw[0] < vw[1]:
            raise InputError(f"v_window_v must be a pair (V_lo, V_hi) with V_lo < V_hi [V], got {v_window_v}")
        for nm_, val in (("k_p_n_per_m", k_p_n_per_m), ("d33_m_per_v", d33_m_per_v)):
            if val is None or not (math.isfinite(float(val)) and float(val) > 0):
                raise InputError(f"{nm_} must be a positive finite number with v_window_v, got {val}")
        v_window_v = vw
    if abs(exc.fs_hz - dp.fs_hz) > 1e-9 * dp.fs_hz:
        raise InputError(f"excitation fs_hz {exc.fs_hz} differs from the plant's {dp.fs_hz}")
    _check_controlled_lines(exc, config.harmonics, dp.fs_hz)
    kernel = kernel or _closed_loop_kernel
    lp = loop_plant(dp, te_input, actuator_input, error_output, actuator_output)
    fs = dp.fs_hz
    N = exc.n_samples
    mesh_hz = float(exc.mesh_hz[-1])
    harm = np.asarray(config.harmonics, dtype=float)
    nh = len(harm)
    model = config.model
    dc = int(delay_samples)
    tail_n = int(round((tail_s if tail_s is not None else max(0.2 * exc.t_s[-1], 0.05)) * fs))
    tail_n = min(max(tail_n, 1), N)
    n_tail = N - tail_n
    nb = max(int(round(fs * 0.005)), 1)
    dec = max(int(math.ceil(N / max_history)), 1)
    phase = np.ascontiguousarray(exc.teeth * exc.shaft_phase_rad)
    te = np.ascontiguousarray(exc.te_m)

    # ---- open-loop pass: the uncontrolled disturbance
    empty2 = np.zeros((1, 0))
    empty = np.zeros(0)
    ip0 = np.array([FORM_OFF, 1, 0, 0, 0, N, n_tail, dec, nb, dc, 1], dtype=np.int64)
    fp0 = np.array([0.0, 0.0, 1.0, 0.0, math.inf, math.inf, math.inf])
    P_run, dsc_run = exact_te_plant(lp, dp, exc)
    out0 = kernel(P_run, dsc_run, te, phase, harm, np.zeros(nh), np.zeros(nh), np.zeros(1), np.zeros(1),
                  empty2, empty, empty, ip0, fp0)
    tail_d = out0[4]
    d_power = float(np.mean(tail_d ** 2)) if tail_n else 0.0
    d_peak = float(np.max(np.abs(out0[1]))) if len(out0[1]) else 0.0
    d_peak = max(d_peak, float(np.max(np.abs(tail_d))) if tail_n else 0.0, 1e-30)

    # ---- model Shat
    rng_seed = np.random.SeedSequence([int(seed), 7])
    s_m1, s_m2, s_v = [np.random.default_rng(s) for s in rng_seed.spawn(3)]
    f_lines = harm * mesh_hz
    om = 2 * np.pi * f_lines / fs
    s_true = secondary_path(dp, f_lines, dc, lp.act_index, lp.err_index, lp.te_index)
    M = int(model.fir_taps)
    ir = impulse_response(lp, max(M, 4096), dc)
    n_on = 0
    idmode = 0
    v = empty
    shmode = 0
    g = s_true * model.perturbation * np.exp(-1j * om * model.extra_delay)
    shat0 = np.zeros(M)
    if model.kind in ("identified", "online"):
        idmode = 1 if model.kind == "identified" else 2
        shmode = 1
        n_on = int(round(model.id_duration_s * fs))
        if n_on >= N - tail_n:
            raise InputError(f"model id_duration_s={model.id_duration_s} leaves no time for control before the tail")
        probe = model.probe_rms
        if probe is None:
            probe = math.sqrt(d_power * 10 ** (model.probe_snr_db / 10)) / max(np.linalg.norm(ir), 1e-300)
        v = probe * s_v.standard_normal(N)
        if model.kind == "identified":
            v[n_on:] = 0.0
        else:
            v[n_on:] *= 0.1  # auxiliary noise during control: -20 dB of the probe
    else:
        if config.form == "fir":
            ir_m = np.concatenate([np.zeros(model.extra_delay), ir])[:M] * (1 + model.gain_error)
            shat0 = fir_matching(ir_m, M, om, g)
            shmode = 1
    if config.form == "fir" and model.kind in ("exact", "perturbed"):
        g_est = fir_response(shat0, om)
    else:
        g_est = g  # identified models are judged by the exact model's bound (they approximate it)
    # run-up: the narrowband model at the instantaneous mesh frequency (per-sample gains)
    runup = not exc.constant_speed
    g_re_k, g_im_k = np.ascontiguousarray(g_est.real), np.ascontiguousarray(g_est.imag)
    bound_f = [mesh_hz]
    if runup:
        fm = np.asarray(exc.mesh_hz, dtype=float)
        bound_f = list(np.linspace(fm.min(), fm.max(), 5))
        if track_model and config.form == "narrowband" and model.kind in ("exact", "perturbed"):
            grid = np.linspace(fm.min(), fm.max(), 2001)
            g_ps = np.empty((nh, N), complex)
            for k, hk in enumerate(harm):
                sg = secondary_path(dp, hk * grid, dc, lp.act_index, lp.err_index, lp.te_index)
                sg = sg * model.perturbation * np.exp(-2j * np.pi * hk * grid / fs * model.extra_delay)
                g_ps[k] = np.interp(fm, grid, sg.real) + 1j * np.interp(fm, grid, sg.imag)
            g_re_k, g_im_k = np.ascontiguousarray(g_ps.real.ravel()), np.ascontiguousarray(g_ps.imag.ravel())

    # ---- noise
    ref_ch = 1 if config.form == "fir" else 2 * nh
    ref_power = nh / 2.0 if config.form == "fir" else 0.5
    m1_rms = noise_rms_for_snr(ref_power, snr_ref_db)
    m1 = m1_rms * s_m1.standard_normal((ref_ch, N)) if m1_rms > 0 else empty2
    m2_rms = noise_rms_for_snr(d_power, snr_err_db)
    m2 = m2_rms * s_m2.standard_normal(N) if m2_rms > 0 else empty

    # ---- step size
    # (a run-up: the smallest bound over 5 frequencies of the ramp, each with its own model gain)
    bound = None
    try:
        for fb in bound_f:
            gb = g_est   # a fixed model (final frequency) is judged against the true S at fb
            if len(g_re_k) > nh:
                k_n = int(np.argmin(np.abs(np.asarray(exc.mesh_hz) - fb)))
                gb = g_re_k[k_n::N] + 1j * g_im_k[k_n::N]
            b = stability_bound(dp, config, fb, dc, shat_gains=gb, lp=lp, method=bound_method,
                                ref_noise_power=(m1_rms ** 2 if config.form == "fir" else 0.0))
            if bound is None or b.mu_max < bound.mu_max:
                bound = b
    except StabilityError:
        bound = None
        if check_stability:
            raise
    mu = config.mu
    if mu is None:
        if bound is None:
            raise StabilityError("no stable default mu: the model phase error is >= 90 deg")
        mu = bound.mu_default
    elif check_stability and bound is not None and mu > bound.mu_max:
        raise StabilityError(f"mu={mu:.4g} exceeds the stability bound mu_max={bound.mu_max:.4g} ({bound.rule})")

    form = FORM_FIR if config.form == "fir" else FORM_NB
    L = int(config.taps) if form == FORM_FIR else 1
    w0 = np.zeros(L if form == FORM_FIR else 2 * nh)
    # divergence: error 1e3 x the uncontrolled peak; command 1e6 x the force that would cancel it
    f_req = d_peak / max(np.min(np.abs(s_true)), 1e-300)
    ip = np.array([form, L, int(config.normalized), shmode, idmode, n_on, n_tail, dec, nb, dc, M], dtype=np.int64)
    kp_, s_lo, s_hi = 0.0, -math.inf, math.inf
    if v_window_v is not None:
        kp_, s_lo, s_hi = float(k_p_n_per_m), float(d33_m_per_v) * v_window_v[0], float(d33_m_per_v) * v_window_v[1]
        if not (1.0 + kp_ * lp.dsc[3] > 0):
            raise InputError("the stack stiffness and the plant's displacement feedthrough give 1 + K_p x_f <= 0")
        # a clamped stack can demand |F| up to K_p (|x_r| + d33 |V|): widen the divergence guard by that
        f_req = max(f_req, kp_ * (1e3 * max(abs(s_lo), abs(s_hi)) + 1e-3))
    fp = np.array([mu, config.leak, config.eps, model.id_mu if idmode == 1 else model.online_mu,
                   float(f_sat_n), 1e3 * d_peak + 10 * (m2_rms * 6), 1e6 * f_req + 1e-300, kp_, s_lo, s_hi])
    if idmode == 2:
        fp[F_MUID] = model.id_mu
    out = kernel(P_run, dsc_run, te, phase, harm, g_re_k, g_im_k, shat0, w0, m1, m2, v, ip, fp)
    lc, e_dec, f_dec, x_dec, tail_e, tail_f, tail_x, w, sh, n_done, diverged, tail_y, n_sat = out
    res = _assemble(exc, fs, N, n_done, bool(diverged), n_on, n_tail, tail_n, dec, nb, harm, mesh_hz, dc, config,
                    mu, bound, lc, e_dec, f_dec, x_dec, tail_y, tail_f, tail_x, tail_d, phase, w, sh, f_sat_n, out0)
    res.tail_e_measured = tail_e
    # the uncontrolled run with the same sensor noise (same draw): like-with-like spectra and learning curves
    m2_tail = m2[n_tail:] if len(m2) else 0.0
    res.tail_e_uncontrolled_measured = np.asarray(tail_d) + m2_tail
    d_dec = np.asarray(out0[1][:(N - 1) // dec + 1], dtype=float)
    i_dec = np.arange(len(d_dec)) * dec
    meas0 = d_dec + (m2[i_dec] if len(m2) else 0.0)
    n_lc = len(res.lc_t_s)
    blk = i_dec // nb
    sel = blk < n_lc
    cnt = np.bincount(blk[sel], minlength=n_lc)
    ms0 = np.bincount(blk[sel], weights=meas0[sel] ** 2, minlength=n_lc) / np.maximum(cnt, 1)
    res.lc_db_uncontrolled = 10 * np.log10(np.maximum(ms0, 1e-300))
    res.force_clamped_samples = int(n_sat[0])
    res.voltage_clamped_samples = int(n_sat[1])
    res.saturated = bool(res.saturated or n_sat[0] > 0 or n_sat[1] > 0)
    res.saturation = [nm_ for nm_, c in (("force", n_sat[0]), ("voltage", n_sat[1])) if c > 0]
    _line_verdict(res, lp, exc, phase, e_dec, m2, dec, n_on, harm, config, g_est, m1_rms, m2_rms, f_sat_n,
                  (kp_, s_lo, s_hi))
    if res.saturation:
        lim = []
        if n_sat[0] > 0:
            lim.append(f"force limit {f_sat_n:.4g} N (or N m) bit at {int(n_sat[0])} samples")
        if n_sat[1] > 0:
            lim.append(f"stack-voltage window [{v_window_v[0]:.4g}, {v_window_v[1]:.4g}] V bit at "
                       f"{int(n_sat[1])} samples")
        res.verdict = f"{res.verdict}; saturated: " + ", ".join(lim)
    res.model_tracking = "instantaneous" if len(g_re_k) > nh else ("final" if runup else "constant speed")
    res.mesh_hz_start = float(exc.mesh_hz[0])
    return res


def _assemble(exc, fs, N, n_done, diverged, n_on, n_tail, tail_n, dec, nb, harm, mesh_hz, dc, config, mu, bound,
              lc, e_dec, f_dec, x_dec, tail_e, tail_f, tail_x, tail_d, phase, w, sh, f_sat_n, out0):
    t_on = n_on / fs
    n_lc = max(n_done // nb, 1)
    lc_mean = lc[:n_lc] / nb
    lc_t = (np.arange(n_lc) + 0.5) * nb / fs
    # learning-curve plotting floor: 100 dB below the uncontrolled mean square (a noise-free run reaches
    # machine precision); convergence is judged on the line envelopes instead (_line_verdict)
    floor = max(float(np.mean(tail_d ** 2)), 1e-300) * 1e-10
    lc_db = 10 * np.log10(np.maximum(lc_mean, floor))
    n_dec = max((n_done - 1) // dec + 1, 1) if n_done > 0 else 0
    t_dec = np.arange(n_dec) * dec / fs
    # uncontrolled lines from the open-loop tail
    nw = _tail_window(tail_n, fs, mesh_hz)
    ph_t = phase[N - nw:]
    unc = line_amplitudes(tail_d[tail_n - nw:], ph_t, harm)
    rms_unc = float(np.sqrt(np.mean(tail_d ** 2)))
    if diverged:
        # finite metrics from what ran: the samples before the stop
        good = max(n_done - n_tail, 0)
        verdict = f"diverged at t = {n_done / fs:.4f} s"
        res_amp = np.full(len(harm), np.nan)
        if good > 0:
            e_ok = tail_e[:good]
            res_amp = line_amplitudes(e_ok, phase[n_tail:n_tail + good], harm)
            rms_res = float(np.sqrt(np.mean(e_ok ** 2)))
        else:
            seg = e_dec[:n_dec]
            rms_res = float(np.sqrt(np.mean(seg ** 2))) if n_dec else rms_unc
            res_amp = np.abs(unc) * rms_res / max(rms_unc, 1e-300)
        res_db = _db(res_amp)
        before_stop_db = res_db.tolist()
        fa = np.zeros(len(harm), complex)
        xa = np.zeros(len(harm), complex)
        stroke = float(np.max(np.abs(x_dec[:n_dec]))) if n_dec else 0.0
        f_peak = float(np.max(np.abs(f_dec[:n_dec]))) if n_dec else 0.0
        conv = None
    else:
        e_w, f_w, x_w = tail_e[tail_n - nw:], tail_f[tail_n - nw:], tail_x[tail_n - nw:]
        res_amp = line_amplitudes(e_w, ph_t, harm)
        res_db = _db(res_amp)
        rms_res = float(np.sqrt(np.mean(tail_e ** 2)))
        fa = line_amplitudes(f_w, ph_t, harm)
        xa = line_amplitudes(x_w, ph_t, harm)
        tt = np.arange(len(tail_x))
        xd = tail_x - np.polyval(np.polyfit(tt, tail_x, 1), tt) if len(tail_x) > 2 else tail_x
        stroke = float(np.max(np.abs(xd))) if len(xd) else 0.0
        f_peak = float(np.max(np.abs(tail_f))) if len(tail_f) else 0.0
        conv = None
        verdict = ""   # set from the line envelopes by _line_verdict
        before_stop_db = None
    unc_db = _db(unc)
    att = (unc_db - res_db).tolist()
    res_list = res_db.tolist()
    if diverged:   # a diverged run has no residual or attenuation figure (the levels before it stopped aside)
        att = [None] * len(harm)
        res_list = [None] * len(harm)
    saturated = bool(math.isfinite(f_sat_n) and f_peak >= f_sat_n * (1 - 1e-12))
    return ClosedLoopResult(
        fs_hz=fs, delay_samples=dc, duration_s=N / fs, mesh_hz=mesh_hz, harmonics=tuple(int(h) for h in harm),
        form=config.form, model=config.model.kind, mu=float(mu), mu_max=None if bound is None else bound.mu_max,
        diverged=diverged, diverged_at_s=(n_done / fs) if diverged else None, verdict=verdict,
        uncontrolled_db=unc_db.tolist(), residual_db=res_list, attenuation_db=att,
        residual_before_stop_db=before_stop_db,
        rms_uncontrolled_m_s2=rms_unc, rms_residual_m_s2=rms_res, converged_s=conv,
        force_amp_n=np.abs(fa).tolist(), force_phase_rad=np.angle(fa).tolist(), force_peak_n=f_peak,
        stroke_m=stroke, stroke_amp_m=np.abs(xa).tolist(), xr_amp_m=np.abs(xa).tolist(),
        xr_phase_rad=np.angle(xa).tolist(), saturated=saturated, control_on_s=t_on,
        t_dec_s=t_dec, e_dec=e_dec[:n_dec], f_dec=f_dec[:n_dec], x_dec=x_dec[:n_dec], lc_t_s=lc_t, lc_db=lc_db,
        tail_t_s=(n_tail + np.arange(tail_n)) / fs, tail_e=tail_e, tail_f=tail_f, tail_x=tail_x,
        tail_phase_rad=phase[n_tail:], tail_e_uncontrolled=tail_d, weights=np.asarray(w), shat=np.asarray(sh))


# ----------------------------------------------------------------------------- noise at the line

def line_noise_power(lp: LoopPlant, omegas_rad, shat_gains, mu: float, delay_samples: int, n_window: int,
                     inject: str = "sensor", harmonic_index: int = 0, stride: int = 1) -> float:
    """Expected single-bin DFT power E|X_h|^2, X_h = (2/N) sum_n y(n) e^{-j w_h n} over ``n_window`` = N
    samples, of the PHYSICAL housing acceleration y [m/s^2] when unit-variance white noise drives the
    converged narrowband loop (the exact LTI notch-filter model of :func:`narrowband_loop_matrix`):

    * ``inject="sensor"``: the noise is m2 at the error sensor: y = -T m2 with T = 1 - sensitivity,
      T(w_h) = 1, so a wide notch gives the white floor 4 sigma^2/N and a notch narrower than the bin
      (1/T_tail) less;
    * ``inject="command"``: the noise adds to the actuator command (reference noise m1 fed through
      the converged weights, u = w.(r + m1): variance |w|^2 sigma_1^2 per unit here); it reaches y
      through S AND is then suppressed by the loop's own sensitivity at the line.

    Exact for the sensor case (the loop is LTI); for the command case the m1 terms of the weight
    update are neglected (second order in the noise). ``stride`` > 1: the DFT of the record kept every
    ``stride``-th sample (n_window of those), R(m stride) and cos(w_h stride m) in the sum. E|X|^2 = (4/N^2) [N R(0) + 2 sum_{m=1}^{N-1}
    (N - m) R(m) cos(w_h m)] with R the output autocovariance from the discrete Lyapunov equation.
    Units: (m/s^2)^2 per unit noise variance ((m/s^2)^2 for m2, N^2 or (N m)^2 for the command)."""
    from scipy.linalg import solve_discrete_lyapunov

    if inject not in ("sensor", "command"):
        raise InputError(f"inject must be 'sensor' or 'command', got {inject!r}")
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    A = narrowband_loop_matrix(lp, om, shat_gains, mu, delay_samples)
    if _spectral_radius(A) >= 1.0:
        raise StabilityError(f"mu={mu:.4g}: the loop is unstable, no steady noise level")
    hq, hqd, bac = lp.P[8], lp.P[9], lp.P[7]
    keep = ((hq != 0) | (hqd != 0)) & (bac != 0)
    n = int(keep.sum())
    D = int(delay_samples)
    iz, ig = 2 * n, 2 * n + D
    ns = A.shape[0]
    cy = np.zeros(ns)
    cy[:n], cy[n:2 * n] = hq[keep], hqd[keep]
    cy[iz + D - 1] += lp.dsc[1]
    b = np.zeros(ns)
    if inject == "sensor":
        b[ig + 2 * np.arange(len(om))] = 1.0
    else:
        b[iz] = 1.0
    Pss = solve_discrete_lyapunov(A, np.outer(b, b))
    N = int(n_window)
    st = int(stride)
    As = A if st == 1 else np.linalg.matrix_power(A, st)
    v = Pss @ cy
    r0 = float(cy @ v)
    acc = N * r0
    w0 = float(om[harmonic_index]) * st
    for m in range(1, N):
        v = As @ v
        acc += 2.0 * (N - m) * float(cy @ v) * math.cos(w0 * m)
    return 4.0 * acc / (N * N)
