"""The fused closed loop: plant step + delay line + multichannel FxLMS, one numba loop.

J actuators, K error sensors, H harmonics (narrowband) or L taps (FIR). The adaptive updates are the
steps of :mod:`controllers.steps` (inlined); this loop adds only the plant step, the delay line,
saturation and the records. Its plain-Python twin is :func:`avc.reference.loop_reference`.

Per sample n (the order defines the delays):

0. where another plant takes over at sample n (a drifting stiffness, a mesh-frequency step: records.PlantSwitches),
   the state is mapped onto it (the physical displacement and velocity kept) and its arrays replace the plant's;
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
   w_j <- (1 - mu beta_j) w_j - mu_eff sum_k e_k r_hat_kj; the modified FxLMS (``LoopSettings.modified``,
   narrowband on the FIR models) updates with e_mod_k = e_k - sum_j Shat_kj * (u_j + v_j) + sum_j w_j . r_hat_kj
   instead (the disturbance estimated with the model, plus the error the current weights would give);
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

from controllers.steps import (JIT, dot_buf, energy_buf, lms_update, nb_filter, nb_output, nb_update, nlms_update,
                               push, step_size)

from avc.engine.passes import (PAD, general_pass, guard_limits, harmonic, harmonic_tones, held_inputs, load_plant,
                               map_state, padded_rows, switched_plant, tones_grid, track_peaks, window_gains)
from avc.engine.records import (FORM_FIR, FORM_NB, FORM_OFF, ID_NONE, ID_OFFLINE, ID_ONLINE,  # noqa: F401
                                PHASOR_RESYNC, LoopModel, LoopPlantArrays, LoopRecords, LoopSettings, LoopSignals)

# numba's cache checks only this file's stamp: what it inlines from these files is fingerprinted here, so that
# a change there changes this file too (tests/test_numba_cache.py holds the two together)
SOURCE_DEPENDENCIES = ("controllers/steps.py", "avc/engine/passes.py", "avc/engine/records.py")
DEPENDENCY_DIGEST = "d38cfede22629fee"


@njit(**JIT)
def loop_kernel(plant, signals, model, settings, switches=None):
    """Run the loop on ``plant`` driven by ``signals``, with the controller's ``model`` and ``settings``
    (:mod:`avc.engine.records`); returns its :class:`~avc.engine.records.LoopRecords`. ``switches``
    (records.PlantSwitches, optional): the plants that take over during the run (None: numba prunes
    that code, the run on one plant compiles as if it were not there).

    Short names of the hot locals: J, K, nd, nt, nh, N as in the module docstring; nbk the plant's 2x2
    blocks; s0, s1 the two state components of every block; f, u, x_act, y, e the forces, commands,
    actuator displacements, physical and measured errors of this sample; dc the delay D_c; L, M the
    taps of the controller and of the path models; *_buf and *_head the double buffers and their heads."""
    # with switches the plant's arrays are the loop's own copies, into which the next plant is copied in place
    a_now = plant.a if switches is None else plant.a.copy()
    a11, a12, a21, a22 = a_now[0], a_now[1], a_now[2], a_now[3]
    nbk = a11.shape[0]
    J, K, nd, nt = plant.bu.shape[0], plant.ce.shape[0], plant.bd.shape[0], plant.tone.shape[0]
    N, nh = signals.phase.shape[0], signals.harm.shape[0]
    form, L, M, dc = settings.form, settings.taps, model.shat.shape[2], settings.delay
    n_on, n_tail, dec = settings.n_on, settings.n_tail, settings.dec
    has_d, has_x, has_m1 = signals.d.shape[0] > 0, signals.xref.shape[0] > 0, signals.m1.shape[1] > 0
    has_m2, has_v = signals.m2.shape[0] > 0, signals.v.shape[0] > 0
    has_rhat = signals.rhat.shape[2] > 0
    rhat_in = signals.rhat
    g_ps = model.g_re.shape[3] > 1
    nw = model.w0.shape[1]

    b1, kx, kb = window_gains(plant, settings.kp)
    held = held_inputs(plant)
    # The one-pass loops (J = 1 or 2 actuators, one sensor) run over zero blocks up to nbp, a multiple of
    # PAD: no scalar remainder after the vector loop. The zero blocks stay 0. Below 2 PAD blocks the loop
    # runs scalar anyway and padding would only add work (benchmarks/NOTES.md).
    nbp = (nbk + PAD - 1) // PAD * PAD if nbk >= 2 * PAD else nbk
    s0 = np.zeros(nbp)
    s1 = np.zeros(nbp)
    rows = padded_rows(plant, nbp)
    a11p, a12p, a21p, a22p = rows[0], rows[1], rows[2], rows[3]
    ce00, ce01, cx00, cx01, bu00, bu01 = rows[4], rows[5], rows[6], rows[7], rows[8], rows[9]
    cx10, cx11, bu10, bu11 = rows[10], rows[11], rows[12], rows[13]   # the second actuator's (J = 2)
    # the first tone's gains (Re, Im) onto s0 and s1
    tone_s0_re, tone_s0_im, tone_s1_re, tone_s1_im = rows[14], rows[15], rows[16], rows[17]
    tone_rows = np.ascontiguousarray(plant.tone.reshape(nt * 4, nbk))
    if switches is not None:
        tone_rows = tone_rows.copy()
    siso = J == 1 and K == 1 and nd == 1
    any_held = np.any(held)
    ded00 = plant.ded[0, 0] if siso else 0.0
    deu00 = plant.deu[0, 0]
    dxd00 = plant.dxd[0, 0] if siso else 0.0
    dxu00 = plant.dxu[0, 0]
    ng = plant.tone_grid.shape[1]
    h_tone = harmonic_tones(plant.tone_order, signals.harm)
    # the one tone's increment inside a one-pass loop (J = 1, or J = 2 on one sensor), not a pass of its own
    in_pass = nt == 1 and ng == 0 and not any_held and (siso or (J == 2 and K == 1))
    grid_rows = np.ascontiguousarray(plant.tone_grid.reshape(nt * ng * 4, nbk))
    delay_line = np.zeros((J, dc))
    f, u, x_act, v_now = np.zeros(J), np.zeros(J), np.zeros(J), np.zeros(J)
    y, e, g_e = np.zeros(K), np.zeros(K), np.zeros(K)
    tone_cos, tone_sin = np.zeros(nt), np.zeros(nt)
    weights = model.w0.copy()
    shat = model.shat.copy()
    lx = max(L, M)
    x_buf = np.zeros(2 * lx)
    r_buf = np.zeros((K, J, 2 * L))
    v_buf = np.zeros((J, 2 * M))
    cs_buf = np.zeros((nh, 2, 2 * M))
    st_modified = settings.modified
    u_buf = np.zeros((J, 2 * M if st_modified else 0))   # the modified update's command history
    u_pos = np.zeros(1, dtype=np.int64)   # its head (in an array: no extra scalar carried through the hot loops)
    ref_cos, ref_sin = np.zeros(nh), np.zeros(nh)
    r_cos, r_sin = np.zeros((K, J, nh)), np.zeros((K, J, nh))
    r_buf00 = r_buf[0, 0]              # single-channel views, made once
    shat00 = shat[0, 0]
    weights0 = weights[0]
    r_cos00 = r_cos[0, 0]
    r_sin00 = r_sin[0, 0]
    x_head, r_head, v_head, cs_head = 0, 0, 0, 0
    block_energy = np.zeros(N // settings.lc_block + 1)
    ndc = N // dec + 1
    e_dec, f_dec, x_dec = np.zeros((ndc, K)), np.zeros((ndc, J)), np.zeros((ndc, J))
    ntl = max(N - n_tail, 0)
    tail_e, tail_f, tail_x, tail_y = np.zeros((ntl, K)), np.zeros((ntl, J)), np.zeros((ntl, J)), np.zeros((ntl, K))
    nwh = N // settings.w_dec + 1 if settings.w_dec > 0 else 0
    w_hist = np.zeros((nwh, J, nw))
    n_saturated = np.zeros(2, dtype=np.int64)
    diverged = False
    n_done = N
    # settings as locals (loads hoisted out of the sample loop)
    st_f_sat, st_v_lim, st_kp = settings.f_sat, settings.v_lim, settings.kp
    st_s_lo, st_s_hi = settings.s_lo, settings.s_hi
    st_id_mode, st_mu_id, st_mu_online, st_eps = settings.id_mode, settings.mu_id, settings.mu_online, settings.eps
    st_normalized, st_mu, st_leak, st_shat_fir = settings.normalized, settings.mu, settings.leak, settings.shat_fir
    st_lc_block, st_w_dec = settings.lc_block, settings.w_dec
    st_e_lim, st_u_lim = settings.e_lim, settings.u_lim
    guard = settings.g_l1.shape[0] > 0 and has_d   # the causal limits (records.LoopSettings)
    run_pk = np.zeros(nd)                     # max |d_m| so far
    if guard:
        st_e_lim, st_u_lim = guard_limits(settings.g_l1, run_pk, settings.e_lim, settings.e_scale, settings.u_lim,
                                          settings.u_scale)
    plant_dxd, plant_dxu, plant_ded, plant_deu = plant.dxd, plant.dxu, plant.ded, plant.deu
    plant_cx, plant_ce, plant_bu, plant_bd = plant.cx, plant.ce, plant.bu, plant.bd
    k_sw, n_switch = 0, -1    # the next switch and its sample (records.PlantSwitches)
    if switches is not None:
        plant_dxd, plant_dxu = plant_dxd.copy(), plant_dxu.copy()
        plant_ded, plant_deu = plant_ded.copy(), plant_deu.copy()
        plant_cx, plant_ce, plant_bu, plant_bd = plant_cx.copy(), plant_ce.copy(), plant_bu.copy(), plant_bd.copy()
        if switches.at.shape[0] > 0:
            n_switch = switches.at[0]
    tone_order, grid_u0, grid_du = plant.tone_order, plant.grid_u0, plant.grid_du
    d, phase, harm, xref = signals.d, signals.phase, signals.harm, signals.xref
    m1, m2, v_probe = signals.m1, signals.m2, signals.v
    model_g_re, model_g_im = model.g_re, model.g_im
    # n % dc, n // lc_block, n % lc_block, n // dec, n % dec as counters (no division)
    slot, k_block, n_in_block, k_dec, n_in_dec = -1, 0, 0, 0, 0
    k_rot, rotating = 0, settings.phase_step != 0.0   # samples since the tones' cos/sin came from the phase
    rot_c, rot_s = np.cos(tone_order * settings.phase_step), np.sin(tone_order * settings.phase_step)
    for n in range(N):
        if switches is not None and n == n_switch:   # another plant from this instant on: the state mapped onto it
            pk = switched_plant(plant, switches, k_sw)
            if switches.transfer.shape[1] > 0:
                map_state(s0, s1, switches.transfer[k_sw], nbk)
            any_held = load_plant(pk, nbp, settings.kp, rows, a_now, tone_rows, plant_ce, plant_cx, plant_bu,
                                  plant_bd, plant_deu, plant_ded, plant_dxu, plant_dxd, b1, kx, kb, held)
            ded00 = pk.ded[0, 0] if siso else 0.0
            deu00 = pk.deu[0, 0]
            dxd00 = pk.dxd[0, 0] if siso else 0.0
            dxu00 = pk.dxu[0, 0]
            in_pass = nt == 1 and ng == 0 and not any_held and (siso or (J == 2 and K == 1))
            k_sw += 1
            n_switch = switches.at[k_sw] if k_sw < switches.at.shape[0] else -1
        slot += 1
        if slot == dc:
            slot = 0
        if guard:
            grew, finite = track_peaks(d, n, run_pk)
            if not finite:         # a non-finite disturbance sample: stop here (the caller names it)
                diverged = True
                n_done = n
                break
            if grew:
                st_e_lim, st_u_lim = guard_limits(settings.g_l1, run_pk, settings.e_lim, settings.e_scale,
                                                  settings.u_lim, settings.u_scale)
        # 1. forces out of the delay lines, force clamp, start-of-hold voltage window
        for j in range(J):            # (a loop of one actuator costs next to nothing here)
            fj = delay_line[j, slot]
            if fj > st_f_sat[j]:
                fj = st_f_sat[j]
                n_saturated[0] += 1
            elif fj < -st_f_sat[j]:
                fj = -st_f_sat[j]
                n_saturated[0] += 1
            f[j] = fj
        if st_v_lim:
            for j in range(J):
                if st_kp[j] == 0.0:
                    continue
                x0 = 0.0
                for dd in range(nd):
                    if has_d:
                        x0 += plant_dxd[j, dd] * d[n, dd]
                for jj in range(J):
                    if jj != j:
                        x0 += plant_dxu[j, jj] * f[jj]
                for i in range(nbk):
                    x0 += plant_cx[j, 0, i] * s0[i] + plant_cx[j, 1, i] * s1[i]
                flo = st_kp[j] * (st_s_lo[j] - x0) / kx[j]
                fhi = st_kp[j] * (st_s_hi[j] - x0) / kx[j]
                if f[j] > fhi:
                    f[j] = fhi
                    n_saturated[1] += 1
                elif f[j] < flo:
                    f[j] = flo
                    n_saturated[1] += 1
        # the tones' cos/sin: from the phase, or (a ramp) rotated by (cos, sin)(order_t phase_step), exact but for
        # round-off (~eps a step), and from the phase again every PHASOR_RESYNC samples (here: see passes.py)
        if k_rot == 0:
            for t in range(nt):
                tone_cos[t] = math.cos(tone_order[t] * phase[n])
                tone_sin[t] = math.sin(tone_order[t] * phase[n])
        else:
            for t in range(nt):
                c_ = tone_cos[t]
                tone_cos[t] = c_ * rot_c[t] - tone_sin[t] * rot_s[t]
                tone_sin[t] = tone_sin[t] * rot_c[t] + c_ * rot_s[t]
        k_rot = k_rot + 1 if rotating and k_rot + 1 < PHASOR_RESYNC else 0
        # 2.-3. outputs at the sample instant and the exact one-sample state update, fused over blocks;
        # the one-pass loops add the first tone's increment (zero unless in_pass)
        cos_t = tone_cos[0] if in_pass else 0.0
        sin_t = tone_sin[0] if in_pass else 0.0
        if siso:                   # the single-channel case: scalars, one pass, as vectorisable as it gets
            f0 = f[0]
            dn = d[n, 0] if has_d else 0.0
            yk = ded00 * dn + deu00 * f0
            xk = dxd00 * dn + dxu00 * f0
            if not (n_in_dec == 0 or n >= n_tail):   # x_j(n) is summed only where it is recorded
                for i in range(nbp):
                    q0 = s0[i]
                    q1 = s1[i]
                    yk += ce00[i] * q0 + ce01[i] * q1
                    s0[i] = ((a11p[i] * q0 + a12p[i] * q1 + bu00[i] * f0)
                             + (tone_s0_re[i] * cos_t - tone_s0_im[i] * sin_t))
                    s1[i] = ((a21p[i] * q0 + a22p[i] * q1 + bu01[i] * f0)
                             + (tone_s1_re[i] * cos_t - tone_s1_im[i] * sin_t))
            else:
                for i in range(nbp):
                    q0 = s0[i]
                    q1 = s1[i]
                    yk += ce00[i] * q0 + ce01[i] * q1
                    xk += cx00[i] * q0 + cx01[i] * q1
                    s0[i] = ((a11p[i] * q0 + a12p[i] * q1 + bu00[i] * f0)
                             + (tone_s0_re[i] * cos_t - tone_s0_im[i] * sin_t))
                    s1[i] = ((a21p[i] * q0 + a22p[i] * q1 + bu01[i] * f0)
                             + (tone_s1_re[i] * cos_t - tone_s1_im[i] * sin_t))
            y[0] = yk
            x_act[0] = xk
        else:
            for k in range(K):
                acc = 0.0
                if has_d:
                    for dd in range(nd):
                        acc += plant_ded[k, dd] * d[n, dd]
                for j in range(J):
                    acc += plant_deu[k, j] * f[j]
                y[k] = acc
            for j in range(J):
                acc = 0.0
                if has_d:
                    for dd in range(nd):
                        acc += plant_dxd[j, dd] * d[n, dd]
                for jj in range(J):
                    acc += plant_dxu[j, jj] * f[jj]
                x_act[j] = acc
            if J == 2 and K == 1:   # two actuators on one sensor: still one pass
                f0 = f[0]
                f1 = f[1]
                yk = y[0]
                xk0 = x_act[0]
                xk1 = x_act[1]
                for i in range(nbp):
                    q0 = s0[i]
                    q1 = s1[i]
                    yk += ce00[i] * q0 + ce01[i] * q1
                    xk0 += cx00[i] * q0 + cx01[i] * q1
                    xk1 += cx10[i] * q0 + cx11[i] * q1
                    s0[i] = ((a11p[i] * q0 + a12p[i] * q1 + bu00[i] * f0 + bu10[i] * f1)
                             + (tone_s0_re[i] * cos_t - tone_s0_im[i] * sin_t))
                    s1[i] = ((a21p[i] * q0 + a22p[i] * q1 + bu01[i] * f0 + bu11[i] * f1)
                             + (tone_s1_re[i] * cos_t - tone_s1_im[i] * sin_t))
                y[0] = yk
                x_act[0] = xk0
                x_act[1] = xk1
            else:                     # any J, K: one pass per output row, then the state update
                general_pass(s0, s1, y, x_act, f, a11, a12, a21, a22, plant_ce, plant_cx, plant_bu, K, J, nbk)
        if any_held:
            for dd in range(nd):
                if not held[dd]:
                    continue
                dn = d[n, dd]
                for i in range(nbk):
                    s0[i] += plant_bd[dd, 0, i] * dn
                    s1[i] += plant_bd[dd, 1, i] * dn
        if ng > 0:   # run-up: the exact tone gains at the instantaneous frequency (cubic Lagrange)
            tones_grid(s0, s1, grid_rows, ng, nt, nbk, grid_u0 + n * grid_du, tone_cos, tone_sin)
        elif not in_pass:   # exact increments of the continuous tones (own pass: keeps SIMD)
            for t in range(nt):
                cos_t = tone_cos[t]
                sin_t = tone_sin[t]
                g_s0_re = tone_rows[4 * t]
                g_s0_im = tone_rows[4 * t + 1]
                g_s1_re = tone_rows[4 * t + 2]
                g_s1_im = tone_rows[4 * t + 3]
                for i in range(nbk):
                    s0[i] += g_s0_re[i] * cos_t - g_s0_im[i] * sin_t
                    s1[i] += g_s1_re[i] * cos_t - g_s1_im[i] * sin_t
        if st_v_lim:   # the same window at the end of the hold: x_j(n+1) = X1 + b1 (f' - f), implicit in f'
            for j in range(J):
                if st_kp[j] == 0.0:
                    continue
                x1 = 0.0
                for i in range(nbk):
                    x1 += plant_cx[j, 0, i] * s0[i] + plant_cx[j, 1, i] * s1[i]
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
                    n_saturated[1] += 1
                    for i in range(nbk):
                        s0[i] += plant_bu[j, 0, i] * df
                        s1[i] += plant_bu[j, 1, i] * df
                    for k in range(K):
                        y[k] += plant_deu[k, j] * df
                    for jj in range(J):
                        x_act[jj] += plant_dxu[jj, j] * df
                    f[j] = f2
        bad = False
        if siso:
            ek = y[0]
            if has_m2:
                ek += m2[n, 0]
            e[0] = ek
            bad = not (abs(ek) <= st_e_lim)
        else:
            for k in range(K):
                ek = y[k]
                if has_m2:
                    ek += m2[n, k]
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
                v_now[j] = v_probe[n, j]
        if st_id_mode > 0:
            v_head_j = v_head
            for j in range(J):
                v_head_j = push(v_buf[j], v_head, M, v_now[j])
            v_head = v_head_j
            if st_id_mode == ID_ONLINE or n < n_on:
                ven = st_eps
                for j in range(J):
                    ven += energy_buf(v_buf[j], v_head, M)
                for k in range(K):
                    fk = e[k]
                    for j in range(J):
                        fk -= dot_buf(shat[k, j], v_buf[j], v_head, M)
                    gk = (st_mu_id if n < n_on else st_mu_online) * fk / ven
                    for j in range(J):
                        nlms_update(shat[k, j], v_buf[j], v_head, M, gk)
        # 5. controller
        if siso:
            u[0] = 0.0
        else:
            for j in range(J):
                u[j] = 0.0
        if form == FORM_FIR:
            if has_x:
                xn = xref[n]
            else:
                xn = 0.0
                for h in range(nh):
                    xn += harmonic(h_tone[h], tone_cos, tone_sin, harm[h] * phase[n])[0]
            if has_m1:
                xn += m1[0, n]
            x_head = push(x_buf, x_head, lx, xn)
            nrm = 0.0
            r_head_k = r_head
            if siso:               # the same steps on views made once, outside the sample loop
                r_new = rhat_in[0, 0, n] if has_rhat else dot_buf(shat00, x_buf, x_head, M)
                r_head = push(r_buf00, r_head, L, r_new)
                if n >= n_on:
                    if st_normalized:
                        nrm = energy_buf(r_buf00, r_head, L)
                    g = step_size(st_mu, st_normalized, st_eps, nrm)
                    u[0] = dot_buf(weights0, x_buf, x_head, L)
                    lms_update(weights0, r_buf00, r_head, L, st_leak[0], g * e[0])
                r_head_k = r_head
                K_loop = 0
            else:
                K_loop = K
            for k in range(K_loop):
                for j in range(J):
                    r_new = rhat_in[k, j, n] if has_rhat else dot_buf(shat[k, j], x_buf, x_head, M)
                    r_head_k = push(r_buf[k, j], r_head, L, r_new)
                    if st_normalized:
                        nrm += energy_buf(r_buf[k, j], r_head_k, L)
            r_head = r_head_k
            if n >= n_on and not siso:
                g = step_size(st_mu, st_normalized, st_eps, nrm)
                for k in range(K):
                    g_e[k] = g * e[k]
                for j in range(J):
                    u[j] = dot_buf(weights[j], x_buf, x_head, L)
                    for k in range(K):
                        lms_update(weights[j], r_buf[k, j], r_head, L, st_leak[j] if k == 0 else 1.0, g_e[k])
        elif form == FORM_NB and siso and not st_shat_fir:   # one path, model gains: the same steps, scalars
            u0 = 0.0
            nrm = 0.0
            gk = n if g_ps else 0
            for h in range(nh):
                c_, s_ = harmonic(h_tone[h], tone_cos, tone_sin, harm[h] * phase[n])
                if has_m1:
                    c_, s_ = c_ + m1[2 * h, n], s_ + m1[2 * h + 1, n]
                u0 += weights0[h] * c_ + weights0[nh + h] * s_
                rck, rsk = nb_filter(model_g_re[0, 0, h, gk], model_g_im[0, 0, h, gk], c_, s_)
                r_cos00[h] = rck
                r_sin00[h] = rsk
                nrm += rck * rck + rsk * rsk
            if n >= n_on:
                u[0] = u0
                g = step_size(st_mu, st_normalized, st_eps, nrm)
                nb_update(weights0, nh, r_cos00, r_sin00, st_leak[0], g * e[0])
        elif form == FORM_NB and K == 1 and not st_shat_fir:   # one sensor, model gains: per actuator
            nrm = 0.0
            gk = n if g_ps else 0
            for h in range(nh):
                c_, s_ = harmonic(h_tone[h], tone_cos, tone_sin, harm[h] * phase[n])
                if has_m1:
                    c_, s_ = c_ + m1[2 * h, n], s_ + m1[2 * h + 1, n]
                for j in range(J):
                    u[j] += weights[j, h] * c_ + weights[j, nh + h] * s_
                    rck, rsk = nb_filter(model_g_re[0, j, h, gk], model_g_im[0, j, h, gk], c_, s_)
                    r_cos[0, j, h] = rck
                    r_sin[0, j, h] = rsk
                    nrm += rck * rck + rsk * rsk
            if n >= n_on:
                g = step_size(st_mu, st_normalized, st_eps, nrm)
                for j in range(J):
                    nb_update(weights[j], nh, r_cos[0, j], r_sin[0, j], st_leak[j], g * e[0])
            else:
                for j in range(J):
                    u[j] = 0.0
        elif form == FORM_NB:
            if st_shat_fir:
                cs_head -= 1
                if cs_head < 0:
                    cs_head = M - 1
            nrm = 0.0
            for h in range(nh):
                c_, s_ = harmonic(h_tone[h], tone_cos, tone_sin, harm[h] * phase[n])
                if has_m1:
                    c_, s_ = c_ + m1[2 * h, n], s_ + m1[2 * h + 1, n]
                ref_cos[h] = c_
                ref_sin[h] = s_
                for j in range(J):
                    u[j] += weights[j, h] * c_ + weights[j, nh + h] * s_
                if st_shat_fir:
                    cs_buf[h, 0, cs_head] = c_
                    cs_buf[h, 0, cs_head + M] = c_
                    cs_buf[h, 1, cs_head] = s_
                    cs_buf[h, 1, cs_head + M] = s_
                for k in range(K):
                    for j in range(J):
                        if st_shat_fir:
                            rck = dot_buf(shat[k, j], cs_buf[h, 0], cs_head, M)
                            rsk = dot_buf(shat[k, j], cs_buf[h, 1], cs_head, M)
                        else:
                            gk = n if g_ps else 0
                            rck, rsk = nb_filter(model_g_re[k, j, h, gk], model_g_im[k, j, h, gk], c_, s_)
                        r_cos[k, j, h] = rck
                        r_sin[k, j, h] = rsk
                        nrm += rck * rck + rsk * rsk
            if st_modified:   # the commands as they went out (probe included), for Shat * u
                u_head = u_pos[0]
                u_head_j = u_head
                for j in range(J):
                    u_head_j = push(u_buf[j], u_head, M, (u[j] if n >= n_on else 0.0) + v_now[j])
                u_pos[0] = u_head_j
            if n >= n_on:
                g = step_size(st_mu, st_normalized, st_eps, nrm)
                for k in range(K):
                    ek = e[k]
                    if st_modified:   # d_hat_k + the error the current weights would give
                        for j in range(J):
                            ek += (nb_output(weights[j], nh, r_cos[k, j], r_sin[k, j])
                                   - dot_buf(shat[k, j], u_buf[j], u_pos[0], M))
                    g_e[k] = g * ek
                for j in range(J):
                    lk = st_leak[j]
                    for h in range(nh):
                        ac = g_e[0] * r_cos[0, j, h]
                        as_ = g_e[0] * r_sin[0, j, h]
                        for k in range(1, K):
                            ac += g_e[k] * r_cos[k, j, h]
                            as_ += g_e[k] * r_sin[k, j, h]
                        weights[j, h] = lk * weights[j, h] - ac
                        weights[j, nh + h] = lk * weights[j, nh + h] - as_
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
            delay_line[0, slot] = u[0] + v_now[0]
            block_energy[k_block] += e[0] * e[0]
        else:
            esq = 0.0
            for j in range(J):
                delay_line[j, slot] = u[j] + v_now[j]
            for k in range(K):
                esq += e[k] * e[k]
            block_energy[k_block] += esq
        n_in_block += 1
        if n_in_block == st_lc_block:
            n_in_block = 0
            k_block += 1
        if n_in_dec == 0:
            if siso:
                e_dec[k_dec, 0] = e[0]
                f_dec[k_dec, 0] = f[0]
                x_dec[k_dec, 0] = x_act[0]
            else:
                for k in range(K):
                    e_dec[k_dec, k] = e[k]
                for j in range(J):
                    f_dec[k_dec, j] = f[j]
                    x_dec[k_dec, j] = x_act[j]
        n_in_dec += 1
        if n_in_dec == dec:
            n_in_dec = 0
            k_dec += 1
        if n >= n_tail:
            kt = n - n_tail
            if siso:
                tail_e[kt, 0] = e[0]
                tail_y[kt, 0] = y[0]
                tail_f[kt, 0] = f[0]
                tail_x[kt, 0] = x_act[0]
            else:
                for k in range(K):
                    tail_e[kt, k] = e[k]
                    tail_y[kt, k] = y[k]
                for j in range(J):
                    tail_f[kt, j] = f[j]
                    tail_x[kt, j] = x_act[j]
        if nwh > 0 and n % st_w_dec == 0:
            kw = n // st_w_dec
            for j in range(J):
                for m in range(nw):
                    w_hist[kw, j, m] = weights[j, m]
    return LoopRecords(block_error_energy=block_energy, error=e_dec, force=f_dec, actuator_displacement=x_dec,
                       tail_error=tail_e, tail_force=tail_f, tail_displacement=tail_x, tail_physical_error=tail_y,
                       weights=weights, path_models=shat, n_done=n_done, diverged=diverged, n_saturated=n_saturated,
                       weight_history=w_hist)
