"""The fused closed loop: plant step + delay line + multichannel FxLMS, one numba loop.

J actuators, K error sensors, H harmonics (narrowband) or L taps (FIR). The adaptive updates are the
steps of :mod:`controllers.steps` (inlined); this loop adds only the plant step, the delay line,
saturation and the records. Its plain-Python twin is :func:`avc.engine.reference.loop_reference`.

Per sample n (the order defines the delays):

1. each actuator's force f_j(n) comes out of its computational-delay line (D_c >= 1 samples: the
   command computed at sample n acts from sample n + D_c), clamped to +-f_sat_j and, for a stack,
   to the voltage window K_p (d33 V_lo - x_r) <= f <= K_p (d33 V_hi - x_r) (at both ends of the hold);
2. outputs at the sample instant: errors y_k(n) (physical) and e_k(n) = y_k(n) + m2_k(n) (measured),
   actuator-coordinate displacements x_j(n);
3. the plant state advances exactly over the sample: actuators and held disturbance inputs by their
   ZOH gains, tone inputs by their exact one-sample increments Re(G e^{j r phi(n)});
   (at a constant speed the cos/sin of r phi(n) rotate from sample n - 1's: LoopSettings.phase_step);
4. identification (offline before n_on, or online throughout): the FIR path models Shat_kj adapt
   on the probe noise v_j by NLMS;
5. the controller reads the reference and gives u_j(n); the weights update with e(n) (from n_on on):
   w_j <- (1 - mu beta_j) w_j - mu_eff sum_k e_k r_hat_kj;
6. u_j(n) + v_j(n) enters the delay line.
Before step 1, with the causal guard on (``LoopSettings.g_l1``), the running peak of each disturbance
channel takes in d(n) and the divergence limits follow it; a non-finite d(n) ends the run at n. The run
ends (diverged) wherever |e_k| or |u_j| leaves its limit.
The records and their array layouts: :mod:`avc.engine.records`. Units: the plant's (SI).
"""
from __future__ import annotations

import math

import numpy as np
from jit_cache import njit

from controllers.steps import (JIT, dot_buf, energy_buf, lms_update, nb_filter, nb_update, nlms_update, push,
                               step_size)

from avc.engine.passes import (PAD, general_pass, guard_limits, harmonic, harmonic_tones, held_inputs, padded_rows,
                               tones_grid, track_peaks, window_gains)
from avc.engine.records import (FORM_FIR, FORM_NB, FORM_OFF, ID_NONE, ID_OFFLINE, ID_ONLINE,  # noqa: F401
                                PHASOR_RESYNC, LoopModel, LoopPlantArrays, LoopSettings, LoopSignals)

# numba's cache checks only this file's stamp: what it inlines from these files is fingerprinted here, so that
# a change there changes this file too (tests/test_numba_cache.py holds the two together)
SOURCE_DEPENDENCIES = ("controllers/steps.py", "avc/engine/passes.py", "avc/engine/records.py")
DEPENDENCY_DIGEST = "8f474321019012c2"


@njit(**JIT)
def loop_kernel(P, S, Mo, St):
    """Run the loop. Returns (lc, e_dec, f_dec, x_dec, tail_e, tail_f, tail_x, tail_y, w, shat,
    n_done, diverged, n_sat, w_hist): lc (N // lc_block + 1,) sums of sum_k e_k^2 per block; e_dec
    (., K), f_dec, x_dec (., J) every ``dec`` samples; tails (N - n_tail, K or J) from n_tail; the
    final weights (J, nw) and models (K, J, M); n_sat (2,) samples at which a force / voltage clamp
    changed a command; w_hist (., J, nw) every ``w_dec`` samples."""
    a11 = P.a[0]
    a12 = P.a[1]
    a21 = P.a[2]
    a22 = P.a[3]
    nbk = a11.shape[0]
    J = P.bu.shape[0]
    K = P.ce.shape[0]
    nd = P.bd.shape[0]
    nt = P.tone.shape[0]
    N = S.phase.shape[0]
    nh = S.harm.shape[0]
    form = St.form
    L = St.taps
    M = Mo.shat.shape[2]
    dc = St.delay
    n_on = St.n_on
    n_tail = St.n_tail
    dec = St.dec
    has_d = S.d.shape[0] > 0
    has_x = S.xref.shape[0] > 0
    has_m1 = S.m1.shape[1] > 0
    has_m2 = S.m2.shape[0] > 0
    has_v = S.v.shape[0] > 0
    g_ps = Mo.g_re.shape[3] > 1
    nw = Mo.w0.shape[1]

    b1, kx, kb = window_gains(P, St.kp)
    held = held_inputs(P)
    # The one-pass loops (J = 1 or 2 actuators, one sensor) run over zero blocks up to nbp, a multiple of
    # PAD: no scalar remainder after the vector loop (1.2-1.5x on 75 blocks). The zero blocks stay 0.
    # Below 2 PAD blocks the loop runs scalar anyway, and padding 2 blocks to 8 cost 1.3x on a 2-mode plant.
    nbp = (nbk + PAD - 1) // PAD * PAD if nbk >= 2 * PAD else nbk
    s0 = np.zeros(nbp)
    s1 = np.zeros(nbp)
    rows = padded_rows(P, nbp)
    a11p, a12p, a21p, a22p = rows[0], rows[1], rows[2], rows[3]
    ce00, ce01, cx00, cx01, bu00, bu01 = rows[4], rows[5], rows[6], rows[7], rows[8], rows[9]
    cx10, cx11, bu10, bu11 = rows[10], rows[11], rows[12], rows[13]   # the second actuator's (J = 2)
    gq0r, gq0i, gd0r, gd0i = rows[14], rows[15], rows[16], rows[17]   # the first tone's gains
    tone = np.ascontiguousarray(P.tone.reshape(nt * 4, nbk))
    siso = J == 1 and K == 1 and nd == 1
    any_held = np.any(held)
    ded00 = P.ded[0, 0] if siso else 0.0
    deu00 = P.deu[0, 0]
    dxd00 = P.dxd[0, 0] if siso else 0.0
    dxu00 = P.dxu[0, 0]
    ng = P.tone_grid.shape[1]
    h_tone = harmonic_tones(P.tone_order, S.harm)
    # the one tone's increment inside a one-pass loop (J = 1, or J = 2 on one sensor), not a pass of its own
    in_pass = nt == 1 and ng == 0 and not any_held and (siso or (J == 2 and K == 1))
    tgrid = np.ascontiguousarray(P.tone_grid.reshape(nt * ng * 4, nbk))
    ring = np.zeros((J, dc))
    f, u, xr, vn = np.zeros(J), np.zeros(J), np.zeros(J), np.zeros(J)
    y, e, ge = np.zeros(K), np.zeros(K), np.zeros(K)
    tc, ts = np.zeros(nt), np.zeros(nt)
    w = Mo.w0.copy()
    sh = Mo.shat.copy()
    lx = max(L, M)
    xb = np.zeros(2 * lx)
    rb = np.zeros((K, J, 2 * L))
    vb = np.zeros((J, 2 * M))
    cb = np.zeros((nh, 2, 2 * M))
    cn, sn = np.zeros(nh), np.zeros(nh)
    rc, rs = np.zeros((K, J, nh)), np.zeros((K, J, nh))
    rb00 = rb[0, 0]              # single-channel views, made once
    sh00 = sh[0, 0]
    w0v = w[0]
    rc00 = rc[0, 0]
    rs00 = rs[0, 0]
    px, pr, pv, pc = 0, 0, 0, 0
    lc = np.zeros(N // St.lc_block + 1)
    ndc = N // dec + 1
    e_dec = np.zeros((ndc, K))
    f_dec = np.zeros((ndc, J))
    x_dec = np.zeros((ndc, J))
    ntl = max(N - n_tail, 0)
    tail_e, tail_f, tail_x, tail_y = np.zeros((ntl, K)), np.zeros((ntl, J)), np.zeros((ntl, J)), np.zeros((ntl, K))
    nwh = N // St.w_dec + 1 if St.w_dec > 0 else 0
    w_hist = np.zeros((nwh, J, nw))
    n_sat = np.zeros(2, dtype=np.int64)
    diverged = False
    n_done = N
    # settings as locals (loads hoisted out of the sample loop)
    st_f_sat, st_v_lim, st_kp, st_s_lo, st_s_hi = St.f_sat, St.v_lim, St.kp, St.s_lo, St.s_hi
    st_id_mode, st_mu_id, st_mu_online, st_eps = St.id_mode, St.mu_id, St.mu_online, St.eps
    st_normalized, st_mu, st_leak, st_shat_fir = St.normalized, St.mu, St.leak, St.shat_fir
    st_lc_block, st_w_dec = St.lc_block, St.w_dec
    st_e_lim, st_u_lim = St.e_lim, St.u_lim
    guard = St.g_l1.shape[0] > 0 and has_d   # the causal limits (records.LoopSettings)
    run_pk = np.zeros(nd)                     # max |d_m| so far
    if guard:
        st_e_lim, st_u_lim = guard_limits(St.g_l1, run_pk, St.e_lim, St.e_scale, St.u_lim, St.u_scale)
    p_dxd, p_dxu, p_ded, p_deu, p_cx, p_ce, p_bu, p_bd = P.dxd, P.dxu, P.ded, P.deu, P.cx, P.ce, P.bu, P.bd
    p_tone_order, p_grid_u0, p_grid_du = P.tone_order, P.grid_u0, P.grid_du
    s_d, s_phase, s_harm, s_xref, s_m1, s_m2, s_v = S.d, S.phase, S.harm, S.xref, S.m1, S.m2, S.v
    mo_g_re, mo_g_im = Mo.g_re, Mo.g_im
    slot, kl, nl, kd, nd_ = -1, 0, 0, 0, 0   # n % dc, n // lc_block, n // dec as counters (no division)
    k_rot, rotating = 0, St.phase_step != 0.0   # samples since the tones' cos/sin came from the phase
    rot_c, rot_s = np.cos(p_tone_order * St.phase_step), np.sin(p_tone_order * St.phase_step)
    for n in range(N):
        slot += 1
        if slot == dc:
            slot = 0
        if guard:
            grew, finite = track_peaks(s_d, n, run_pk)
            if not finite:         # a non-finite disturbance sample: stop here (the caller names it)
                diverged = True
                n_done = n
                break
            if grew:
                st_e_lim, st_u_lim = guard_limits(St.g_l1, run_pk, St.e_lim, St.e_scale, St.u_lim, St.u_scale)
        # 1. forces out of the delay lines, force clamp, start-of-hold voltage window
        for j in range(J):            # (a J = 1 loop costs ~1 ns: fine here)
            fj = ring[j, slot]
            if fj > st_f_sat[j]:
                fj = st_f_sat[j]
                n_sat[0] += 1
            elif fj < -st_f_sat[j]:
                fj = -st_f_sat[j]
                n_sat[0] += 1
            f[j] = fj
        if st_v_lim:
            for j in range(J):
                if st_kp[j] == 0.0:
                    continue
                x0 = 0.0
                for dd in range(nd):
                    if has_d:
                        x0 += p_dxd[j, dd] * s_d[n, dd]
                for jj in range(J):
                    if jj != j:
                        x0 += p_dxu[j, jj] * f[jj]
                for i in range(nbk):
                    x0 += p_cx[j, 0, i] * s0[i] + p_cx[j, 1, i] * s1[i]
                flo = st_kp[j] * (st_s_lo[j] - x0) / kx[j]
                fhi = st_kp[j] * (st_s_hi[j] - x0) / kx[j]
                if f[j] > fhi:
                    f[j] = fhi
                    n_sat[1] += 1
                elif f[j] < flo:
                    f[j] = flo
                    n_sat[1] += 1
        # the tones' cos/sin: from the phase, or (a ramp) rotated by (cos, sin)(order_t phase_step), exact but for
        # round-off (~eps a step), and from the phase again every PHASOR_RESYNC samples (here: see passes.py)
        if k_rot == 0:
            for t in range(nt):
                tc[t] = math.cos(p_tone_order[t] * s_phase[n])
                ts[t] = math.sin(p_tone_order[t] * s_phase[n])
        else:
            for t in range(nt):
                c_ = tc[t]
                tc[t] = c_ * rot_c[t] - ts[t] * rot_s[t]
                ts[t] = ts[t] * rot_c[t] + c_ * rot_s[t]
        k_rot = k_rot + 1 if rotating and k_rot + 1 < PHASOR_RESYNC else 0
        # 2.-3. outputs at the sample instant and the exact one-sample state update, fused over blocks;
        # the one-pass loops add the first tone's increment (zero unless in_pass)
        ct = tc[0] if in_pass else 0.0
        st_ = ts[0] if in_pass else 0.0
        if siso:                   # the single-channel case: scalars, one pass, as vectorisable as it gets
            f0 = f[0]
            dn = s_d[n, 0] if has_d else 0.0
            yk = ded00 * dn + deu00 * f0
            xk = dxd00 * dn + dxu00 * f0
            if not (nd_ == 0 or n >= n_tail):   # x_j(n) is read only where it is recorded: 2-4 % here
                for i in range(nbp):
                    q0 = s0[i]
                    q1 = s1[i]
                    yk += ce00[i] * q0 + ce01[i] * q1
                    s0[i] = (a11p[i] * q0 + a12p[i] * q1 + bu00[i] * f0) + (gq0r[i] * ct - gq0i[i] * st_)
                    s1[i] = (a21p[i] * q0 + a22p[i] * q1 + bu01[i] * f0) + (gd0r[i] * ct - gd0i[i] * st_)
            else:
                for i in range(nbp):
                    q0 = s0[i]
                    q1 = s1[i]
                    yk += ce00[i] * q0 + ce01[i] * q1
                    xk += cx00[i] * q0 + cx01[i] * q1
                    s0[i] = (a11p[i] * q0 + a12p[i] * q1 + bu00[i] * f0) + (gq0r[i] * ct - gq0i[i] * st_)
                    s1[i] = (a21p[i] * q0 + a22p[i] * q1 + bu01[i] * f0) + (gd0r[i] * ct - gd0i[i] * st_)
            y[0] = yk
            xr[0] = xk
        else:
            for k in range(K):
                acc = 0.0
                if has_d:
                    for dd in range(nd):
                        acc += p_ded[k, dd] * s_d[n, dd]
                for j in range(J):
                    acc += p_deu[k, j] * f[j]
                y[k] = acc
            for j in range(J):
                acc = 0.0
                if has_d:
                    for dd in range(nd):
                        acc += p_dxd[j, dd] * s_d[n, dd]
                for jj in range(J):
                    acc += p_dxu[j, jj] * f[jj]
                xr[j] = acc
            if J == 2 and K == 1:   # two actuators on one sensor: still one pass
                f0 = f[0]
                f1 = f[1]
                yk = y[0]
                xk0 = xr[0]
                xk1 = xr[1]
                for i in range(nbp):
                    q0 = s0[i]
                    q1 = s1[i]
                    yk += ce00[i] * q0 + ce01[i] * q1
                    xk0 += cx00[i] * q0 + cx01[i] * q1
                    xk1 += cx10[i] * q0 + cx11[i] * q1
                    s0[i] = ((a11p[i] * q0 + a12p[i] * q1 + bu00[i] * f0 + bu10[i] * f1)
                             + (gq0r[i] * ct - gq0i[i] * st_))
                    s1[i] = ((a21p[i] * q0 + a22p[i] * q1 + bu01[i] * f0 + bu11[i] * f1)
                             + (gd0r[i] * ct - gd0i[i] * st_))
                y[0] = yk
                xr[0] = xk0
                xr[1] = xk1
            else:                     # any J, K: one pass per output row, then the state update
                general_pass(s0, s1, y, xr, f, a11, a12, a21, a22, p_ce, p_cx, p_bu, K, J, nbk)
        if any_held:
            for dd in range(nd):
                if not held[dd]:
                    continue
                dn = s_d[n, dd]
                for i in range(nbk):
                    s0[i] += p_bd[dd, 0, i] * dn
                    s1[i] += p_bd[dd, 1, i] * dn
        if ng > 0:   # run-up: the exact tone gains at the instantaneous frequency (cubic Lagrange)
            tones_grid(s0, s1, tgrid, ng, nt, nbk, p_grid_u0 + n * p_grid_du, tc, ts)
        elif not in_pass:   # exact increments of the continuous tones (own pass: keeps SIMD)
            for t in range(nt):
                ct = tc[t]
                st_ = ts[t]
                gqr = tone[4 * t]
                gqi = tone[4 * t + 1]
                gdr = tone[4 * t + 2]
                gdi = tone[4 * t + 3]
                for i in range(nbk):
                    s0[i] += gqr[i] * ct - gqi[i] * st_
                    s1[i] += gdr[i] * ct - gdi[i] * st_
        if st_v_lim:   # the same window at the end of the hold: x_j(n+1) = X1 + b1 (f' - f), implicit in f'
            for j in range(J):
                if st_kp[j] == 0.0:
                    continue
                x1 = 0.0
                for i in range(nbk):
                    x1 += p_cx[j, 0, i] * s0[i] + p_cx[j, 1, i] * s1[i]
                fj = f[j]
                f2 = fj
                hi2 = st_kp[j] * (st_s_hi[j] - x1 + b1[j] * fj) / kb[j]
                lo2 = st_kp[j] * (st_s_lo[j] - x1 + b1[j] * fj) / kb[j]
                if fj > hi2:
                    f2 = hi2
                elif fj < lo2:
                    f2 = lo2
                df = f2 - fj
                if df != 0.0:
                    n_sat[1] += 1
                    for i in range(nbk):
                        s0[i] += p_bu[j, 0, i] * df
                        s1[i] += p_bu[j, 1, i] * df
                    for k in range(K):
                        y[k] += p_deu[k, j] * df
                    for jj in range(J):
                        xr[jj] += p_dxu[jj, j] * df
                    f[j] = f2
        bad = False
        if siso:
            ek = y[0]
            if has_m2:
                ek += s_m2[n, 0]
            e[0] = ek
            bad = not (abs(ek) <= st_e_lim)
        else:
            for k in range(K):
                ek = y[k]
                if has_m2:
                    ek += s_m2[n, k]
                e[k] = ek
                if not (abs(ek) <= st_e_lim):
                    bad = True
        if bad:
            diverged = True
            n_done = n
            break
        # 4. path identification (NLMS on the probe noise)
        if has_v:
            for j in range(J):
                vn[j] = s_v[n, j]
        if st_id_mode > 0:
            pvj = pv
            for j in range(J):
                pvj = push(vb[j], pv, M, vn[j])
            pv = pvj
            if st_id_mode == ID_ONLINE or n < n_on:
                ven = st_eps
                for j in range(J):
                    ven += energy_buf(vb[j], pv, M)
                for k in range(K):
                    fk = e[k]
                    for j in range(J):
                        fk -= dot_buf(sh[k, j], vb[j], pv, M)
                    gk = (st_mu_id if n < n_on else st_mu_online) * fk / ven
                    for j in range(J):
                        nlms_update(sh[k, j], vb[j], pv, M, gk)
        # 5. controller
        if siso:
            u[0] = 0.0
        else:
            for j in range(J):
                u[j] = 0.0
        if form == FORM_FIR:
            if has_x:
                xn = s_xref[n]
            else:
                xn = 0.0
                for h in range(nh):
                    xn += harmonic(h_tone[h], tc, ts, s_harm[h] * s_phase[n])[0]
            if has_m1:
                xn += s_m1[0, n]
            px = push(xb, px, lx, xn)
            nrm = 0.0
            prk = pr
            if siso:               # the same steps on views made once, outside the sample loop
                pr = push(rb00, pr, L, dot_buf(sh00, xb, px, M))
                if n >= n_on:
                    if st_normalized:
                        nrm = energy_buf(rb00, pr, L)
                    g = step_size(st_mu, st_normalized, st_eps, nrm)
                    u[0] = dot_buf(w0v, xb, px, L)
                    lms_update(w0v, rb00, pr, L, st_leak[0], g * e[0])
                prk = pr
                K_loop = 0
            else:
                K_loop = K
            for k in range(K_loop):
                for j in range(J):
                    prk = push(rb[k, j], pr, L, dot_buf(sh[k, j], xb, px, M))
                    if st_normalized:
                        nrm += energy_buf(rb[k, j], prk, L)
            pr = prk
            if n >= n_on and not siso:
                g = step_size(st_mu, st_normalized, st_eps, nrm)
                for k in range(K):
                    ge[k] = g * e[k]
                for j in range(J):
                    u[j] = dot_buf(w[j], xb, px, L)
                    for k in range(K):
                        lms_update(w[j], rb[k, j], pr, L, st_leak[j] if k == 0 else 1.0, ge[k])
        elif form == FORM_NB and siso and not st_shat_fir:   # one path, model gains: the same steps, scalars
            u0 = 0.0
            nrm = 0.0
            gk = n if g_ps else 0
            for h in range(nh):
                c_, s_ = harmonic(h_tone[h], tc, ts, s_harm[h] * s_phase[n])
                if has_m1:
                    c_, s_ = c_ + s_m1[2 * h, n], s_ + s_m1[2 * h + 1, n]
                u0 += w0v[h] * c_ + w0v[nh + h] * s_
                rck, rsk = nb_filter(mo_g_re[0, 0, h, gk], mo_g_im[0, 0, h, gk], c_, s_)
                rc00[h] = rck
                rs00[h] = rsk
                nrm += rck * rck + rsk * rsk
            if n >= n_on:
                u[0] = u0
                g = step_size(st_mu, st_normalized, st_eps, nrm)
                nb_update(w0v, nh, rc00, rs00, st_leak[0], g * e[0])
        elif form == FORM_NB and K == 1 and not st_shat_fir:   # one sensor, model gains: per actuator
            nrm = 0.0
            gk = n if g_ps else 0
            for h in range(nh):
                c_, s_ = harmonic(h_tone[h], tc, ts, s_harm[h] * s_phase[n])
                if has_m1:
                    c_, s_ = c_ + s_m1[2 * h, n], s_ + s_m1[2 * h + 1, n]
                for j in range(J):
                    u[j] += w[j, h] * c_ + w[j, nh + h] * s_
                    rck, rsk = nb_filter(mo_g_re[0, j, h, gk], mo_g_im[0, j, h, gk], c_, s_)
                    rc[0, j, h] = rck
                    rs[0, j, h] = rsk
                    nrm += rck * rck + rsk * rsk
            if n >= n_on:
                g = step_size(st_mu, st_normalized, st_eps, nrm)
                for j in range(J):
                    nb_update(w[j], nh, rc[0, j], rs[0, j], st_leak[j], g * e[0])
            else:
                for j in range(J):
                    u[j] = 0.0
        elif form == FORM_NB:
            if st_shat_fir:
                pc -= 1
                if pc < 0:
                    pc = M - 1
            nrm = 0.0
            for h in range(nh):
                c_, s_ = harmonic(h_tone[h], tc, ts, s_harm[h] * s_phase[n])
                if has_m1:
                    c_, s_ = c_ + s_m1[2 * h, n], s_ + s_m1[2 * h + 1, n]
                cn[h] = c_
                sn[h] = s_
                for j in range(J):
                    u[j] += w[j, h] * c_ + w[j, nh + h] * s_
                if st_shat_fir:
                    cb[h, 0, pc] = c_
                    cb[h, 0, pc + M] = c_
                    cb[h, 1, pc] = s_
                    cb[h, 1, pc + M] = s_
                for k in range(K):
                    for j in range(J):
                        if st_shat_fir:
                            rck = dot_buf(sh[k, j], cb[h, 0], pc, M)
                            rsk = dot_buf(sh[k, j], cb[h, 1], pc, M)
                        else:
                            gk = n if g_ps else 0
                            rck, rsk = nb_filter(mo_g_re[k, j, h, gk], mo_g_im[k, j, h, gk], c_, s_)
                        rc[k, j, h] = rck
                        rs[k, j, h] = rsk
                        nrm += rck * rck + rsk * rsk
            if n >= n_on:
                g = step_size(st_mu, st_normalized, st_eps, nrm)
                for k in range(K):
                    ge[k] = g * e[k]
                for j in range(J):
                    lk = st_leak[j]
                    for h in range(nh):
                        ac = ge[0] * rc[0, j, h]
                        as_ = ge[0] * rs[0, j, h]
                        for k in range(1, K):
                            ac += ge[k] * rc[k, j, h]
                            as_ += ge[k] * rs[k, j, h]
                        w[j, h] = lk * w[j, h] - ac
                        w[j, nh + h] = lk * w[j, nh + h] - as_
            else:
                for j in range(J):
                    u[j] = 0.0
        bad = False
        if siso:
            bad = not (abs(u[0]) <= st_u_lim)
        else:
            for j in range(J):
                if not (abs(u[j]) <= st_u_lim):
                    bad = True
        if bad:
            diverged = True
            n_done = n
            break
        # 6. commands (+ probe) into the delay lines; records
        if siso:
            ring[0, slot] = u[0] + vn[0]
            lc[kl] += e[0] * e[0]
        else:
            esq = 0.0
            for j in range(J):
                ring[j, slot] = u[j] + vn[j]
            for k in range(K):
                esq += e[k] * e[k]
            lc[kl] += esq
        nl += 1
        if nl == st_lc_block:
            nl = 0
            kl += 1
        if nd_ == 0:
            if siso:
                e_dec[kd, 0] = e[0]
                f_dec[kd, 0] = f[0]
                x_dec[kd, 0] = xr[0]
            else:
                for k in range(K):
                    e_dec[kd, k] = e[k]
                for j in range(J):
                    f_dec[kd, j] = f[j]
                    x_dec[kd, j] = xr[j]
        nd_ += 1
        if nd_ == dec:
            nd_ = 0
            kd += 1
        if n >= n_tail:
            kt = n - n_tail
            if siso:
                tail_e[kt, 0] = e[0]
                tail_y[kt, 0] = y[0]
                tail_f[kt, 0] = f[0]
                tail_x[kt, 0] = xr[0]
            else:
                for k in range(K):
                    tail_e[kt, k] = e[k]
                    tail_y[kt, k] = y[k]
                for j in range(J):
                    tail_f[kt, j] = f[j]
                    tail_x[kt, j] = xr[j]
        if nwh > 0 and n % st_w_dec == 0:
            kw = n // st_w_dec
            for j in range(J):
                for m in range(nw):
                    w_hist[kw, j, m] = w[j, m]
    return (lc, e_dec, f_dec, x_dec, tail_e, tail_f, tail_x, tail_y, w, sh, n_done, diverged, n_sat,
            w_hist)
