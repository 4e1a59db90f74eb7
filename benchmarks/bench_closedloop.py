"""Benchmark: the one fused FxLMS loop (avc/engine/kernel.py) on the 75-mode rotor plant (and a
truncated one), against the same loop as a plain numpy per-sample loop and the open-loop plant through
``control.forced_response``; several actuators at once against the same work as separate
single-channel loops; the tones' cos/sin rotated at a constant speed against the library's every sample.
Every row checks its answer.

    python benchmarks/bench_closedloop.py [--json] [--quick]

Targets (one core): narrowband (1 harmonic, Shat a complex gain) >= 8e6 samples/s; FIR L = 32 with a
64-tap FIR Shat >= 6e6 samples/s; both >= 50x the numpy loop; J = 2 actuators, K = 1 sensor, H = 1
>= 5e6 samples/s.
"""
from __future__ import annotations

import gc
import math
import time

import numpy as np

from benchmarks._common import best_time as _time

FS = 20_000.0
MESH_HZ = 300.0




def macs_per_sample(n_blocks: int, form: str, J=1, K=1, taps: int = 32, m: int = 64, n_h: int = 1,
                    n_te: int = 1) -> int:
    """Multiply-adds per sample: plant per block (2K error, 2J displacement, 2J input, 4 state update)
    + 4 per block per exact TE tone; narrowband per harmonic and path: 2 output, 4 filtered reference,
    2 norm, 4 update; FIR: L output per actuator, M filtered reference and 2L update per path."""
    plant = (2 * K + 4 * J + 4 + 4 * n_te) * n_blocks + 2 * K * J
    ctrl = 12 * n_h * J * K if form == "narrowband" else J * taps + K * J * (m + 2 * taps)
    return plant + ctrl


def _inputs(concepts, n, form, n_h=1, taps=32, m=64, cutoff_hz=None, sensors=("housing",)):
    """(arrays, signals, model, settings, rotor loop) of a rotor run with exact models, built from the
    engine's own pieces (no noise, no identification: the hot path)."""
    from avc.engine.arrays import loop_arrays
    from avc.engine.bounds import stability_bound
    from avc.engine.kernel import FORM_FIR, FORM_NB, LoopModel, LoopSettings, LoopSignals
    from avc.engine.paths import impulse_responses, secondary_path
    from avc.engine.rotor import rotor_loop
    from avc.scenario import load_scenario
    from controllers.fxlms import FxLMSConfig, fir_matching

    over = [] if cutoff_hz is None else [f"time.truncate_above_hz={cutoff_hz}"]
    if n_h > 1:   # TE harmonics 10, 5, 3.3 ... um, so that every controlled line carries a disturbance
        over += [f"time.te_harmonics_m=[{', '.join(f'{10e-6 / (h + 1):.3g}' for h in range(n_h))}]",
                 f"time.te_phases_deg=[{', '.join('0' for _ in range(n_h))}]"]
    rl = rotor_loop(load_scenario(overrides=over), "+".join(concepts), MESH_HZ, n / FS, sensors=sensors)
    pl, dr = rl.plant, rl.drive
    J, K = len(pl.actuator_inputs), len(pl.error_outputs)
    arr = loop_arrays(pl, rl.displacement_outputs, dr.tones, MESH_HZ)
    harm = np.arange(1, n_h + 1, dtype=float)
    om = 2 * np.pi * harm * MESH_HZ / FS
    g = np.moveaxis(secondary_path(pl, harm * MESH_HZ, 1), 0, -1)       # (K, J, H)
    cfg = FxLMSConfig(form=form, harmonics=tuple(int(h) for h in harm), taps=taps)
    mu = stability_bound(pl, arr, cfg, MESH_HZ, 1, shat_gains=g).mu_default
    shat = np.zeros((K, J, m))
    if form == "fir":
        ir = impulse_responses(pl, 4096, 1)
        for k in range(K):
            for j in range(J):
                shat[k, j] = fir_matching(ir[k, j], m, om, g[k, j])
    S = LoopSignals(d=dr.d, phase=dr.phase_rad, harm=harm, xref=np.zeros(0), m1=np.zeros((1, 0)),
                    m2=np.zeros((0, K)), v=np.zeros((0, J)))
    Mo = LoopModel(g_re=np.ascontiguousarray(g.real[..., None]), g_im=np.ascontiguousarray(g.imag[..., None]),
                   shat=shat, w0=np.zeros((J, taps if form == "fir" else 2 * n_h)))
    St = LoopSettings(form=FORM_FIR if form == "fir" else FORM_NB, taps=taps if form == "fir" else 1,
                      normalized=False, shat_fir=form == "fir", id_mode=0, n_on=0, n_tail=max(n - 4000, 0),
                      dec=max(n // 2000, 1), lc_block=100, w_dec=0, delay=1, mu=mu, leak=np.ones(J), eps=1e-12,
                      mu_id=0.0, mu_online=0.0, f_sat=np.full(J, math.inf), e_lim=1e6, u_lim=1e12, v_lim=False,
                      kp=np.zeros(J), s_lo=np.full(J, -math.inf), s_hi=np.full(J, math.inf),
                      phase_step=dr.phase_step())
    return arr, S, Mo, St, rl


def numpy_loop(P, S, Mo, St):
    """The same single-channel loop as plain numpy, one sample at a time (vectorised over blocks and
    taps only); no noise, identification or saturation. Returns (tail of the physical error, w)."""
    a = P.a
    bu0, bu1 = P.bu[0]
    c0, c1 = P.ce[0]
    deu, ded = float(P.deu[0, 0]), float(P.ded[0, 0])
    s0 = np.zeros(a.shape[1])
    s1 = np.zeros(a.shape[1])
    w = Mo.w0[0].copy()
    nh = len(S.harm)
    M = Mo.shat.shape[2]
    L = St.taps
    xb = np.zeros(max(L, M))
    rb = np.zeros(L)
    gr, gi = Mo.g_re[0, 0, :, 0], Mo.g_im[0, 0, :, 0]
    N = len(S.phase)
    tail = np.zeros(N - St.n_tail)
    f = 0.0
    for n in range(N):
        e = ded * S.d[n, 0] + deu * f + c0 @ s0 + c1 @ s1
        s0, s1 = a[0] * s0 + a[1] * s1 + bu0 * f, a[2] * s0 + a[3] * s1 + bu1 * f
        for t in range(P.tone.shape[0]):
            c, s_ = math.cos(P.tone_order[t] * S.phase[n]), math.sin(P.tone_order[t] * S.phase[n])
            s0 = s0 + P.tone[t, 0] * c - P.tone[t, 1] * s_
            s1 = s1 + P.tone[t, 2] * c - P.tone[t, 3] * s_
        if St.form == 1:
            c = np.cos(S.harm * S.phase[n])
            sn = np.sin(S.harm * S.phase[n])
            u = w[:nh] @ c + w[nh:] @ sn
            w = np.concatenate([w[:nh] - St.mu * e * (gr * c - gi * sn), w[nh:] - St.mu * e * (gi * c + gr * sn)])
        else:
            xb = np.roll(xb, 1)
            xb[0] = np.sum(np.cos(S.harm * S.phase[n]))
            rb = np.roll(rb, 1)
            rb[0] = Mo.shat[0, 0] @ xb[:M]
            u = w @ xb[:L]
            w = w - St.mu * e * rb
        f = u
        if n >= St.n_tail:
            tail[n - St.n_tail] = e
    return tail, w


def _line_att(out0, out, S):
    """Line attenuation [dB] at the sensor with the largest uncontrolled line."""
    from avc.engine.metrics import line_amplitudes, tail_window

    k = int(np.argmax(np.max(np.abs(out0.tail_physical_error), axis=0)))
    d_tail, e_tail = out0.tail_physical_error[:, k], out.tail_physical_error[:, k]
    ph = S.phase[-len(e_tail):]
    nw = tail_window(len(e_tail), FS, MESH_HZ)
    return float(20 * np.log10(abs(line_amplitudes(d_tail[-nw:], ph[-nw:], [1])[0])
                               / max(abs(line_amplitudes(e_tail[-nw:], ph[-nw:], [1])[0]), 1e-300)))


def cold_compile_s() -> float:
    """Compile time of the fused loop with an empty numba cache (a fresh process)."""
    import os
    import subprocess
    import sys
    import tempfile

    code = ("import time; from avc.studies.fxlms import fxlms_case; from avc.scenario import load_scenario; "
            "s = load_scenario(); t = time.perf_counter(); fxlms_case(s, 'c4', 300.0, duration_s=0.05); "
            "print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def _err(fast, slow):
    """The largest difference over every record of two LoopRecords, relative to the record (at least 1)."""
    return max(float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)), initial=0.0))
               / max(1.0, float(np.max(np.abs(np.asarray(b, float)), initial=0.0)))
               for a, b in ((getattr(fast, f), getattr(slow, f)) for f in fast._fields))


def run(quick: bool = False) -> list:
    import control

    from avc.engine.kernel import FORM_OFF, loop_kernel
    from avc.reference import loop_reference

    n_fast = 200_000 if quick else 2_000_000
    n_slow = 4_000 if quick else 20_000
    rows = []
    for cutoff, label in ((None, "rotor c3, 75 modes"), (FS / 2, "rotor c3 truncated < fs/2 (+ static)")):
        for form in ("narrowband", "fir"):
            tiny = _inputs(("c3",), 300, form, cutoff_hz=cutoff)[:4]
            t0 = time.perf_counter()
            loop_kernel(*tiny)
            compile_s = time.perf_counter() - t0
            ref_err = _err(loop_kernel(*tiny), loop_reference(*tiny))
            P, S, Mo, St, rl = _inputs(("c3",), n_fast, form, cutoff_hz=cutoff)
            t_fast, out = _time(lambda: loop_kernel(P, S, Mo, St), 2 if quick else 3)
            out0 = loop_kernel(P, S, Mo, St._replace(form=FORM_OFF))
            att = _line_att(out0, out, S)
            Ps, Ss, Mos, Sts, _ = _inputs(("c3",), n_slow, form, cutoff_hz=cutoff)
            t_np, (np_tail, _) = _time(lambda: numpy_loop(Ps, Ss, Mos, Sts), 1)
            k_tail = loop_kernel(Ps, Ss, Mos, Sts).tail_physical_error[:, 0]
            d_tail = loop_kernel(Ps, Ss, Mos, Sts._replace(form=FORM_OFF)).tail_physical_error[:, 0]
            np_err = float(np.max(np.abs(np_tail - k_tail)) / max(np.max(np.abs(d_tail)), 1e-300))
            sps, sps_np = n_fast / t_fast, n_slow / t_np
            target = 8e6 if form == "narrowband" else 6e6
            nb = P.a.shape[1]
            rows.append(dict(
                name=f"closed loop {form} ({'1 harmonic, Shat gain' if form == 'narrowband' else 'L=32, 64-tap FIR Shat'}), "
                     f"{label} ({nb} blocks)",
                samples_per_s=sps, realtime_factor=sps / FS, baseline="numpy per-sample loop",
                baseline_samples_per_s=sps_np, ratio=sps / sps_np, compile_s=compile_s,
                ok=bool(ref_err < 1e-12 and np_err < 1e-9 and att > 40.0), target_samples_per_s=target,
                meets_target=bool(sps >= target and sps / sps_np >= 50), macs_per_sample=macs_per_sample(nb, form),
                attenuation_db=att, ref_err=ref_err, numpy_err=np_err, n_samples=n_fast))
    rows.append(_rotation_row(quick))
    rows.extend(_multichannel_rows(quick))
    rows.extend(_library_row(quick, *p) for p in _library_plants())
    # open-loop plant alone: the kernel (controller off, TE held as control.forced_response holds it)
    P, S, Mo, St, rl = _inputs(("c3",), n_fast, "narrowband")
    Ph = P._replace(bd=np.ascontiguousarray(rl.plant.b[list(rl.plant.disturbance_inputs)]),
                    tone=np.zeros((0,) + P.tone.shape[1:]), tone_order=np.zeros(0),
                    tone_grid=np.zeros((0,) + P.tone_grid.shape[1:]))
    Sto = St._replace(form=FORM_OFF)
    t_ol, _ = _time(lambda: loop_kernel(Ph, S, Mo, Sto), 2)
    dp = rl.discrete
    A, B, C, D = dp.state_space_matrices("acc")
    sysd = control.ss(A, B[:, [0]], C[[0]], D[[0]][:, [0]], 1 / FS)
    n_ctl = n_slow * 5
    t0 = time.perf_counter()
    resp = control.forced_response(sysd, T=np.arange(n_ctl) / FS, U=S.d[:n_ctl, 0])
    t_ctl = time.perf_counter() - t0
    Sc = S._replace(d=np.ascontiguousarray(S.d[:n_ctl]), phase=np.ascontiguousarray(S.phase[:n_ctl]))
    y_k = loop_kernel(Ph, Sc, Mo, Sto._replace(dec=1, n_tail=0)).error[:n_ctl, 0]
    y_c = np.asarray(resp.outputs).ravel()
    err = float(np.max(np.abs(y_k - y_c)) / np.max(np.abs(y_c)))
    rows.append(dict(name=f"open-loop plant alone ({P.a.shape[1]} blocks, fused loop, controller off)",
                     samples_per_s=n_fast / t_ol, realtime_factor=n_fast / t_ol / FS,
                     baseline="control.forced_response (discrete ss)", baseline_samples_per_s=n_ctl / t_ctl,
                     ratio=(n_fast / t_ol) / (n_ctl / t_ctl), compile_s=0.0, ok=bool(err < 1e-9),
                     macs_per_sample=macs_per_sample(P.a.shape[1], "narrowband", n_te=0), forced_response_err=err))
    if not quick:
        rows[0]["compile_cold_s"] = cold_compile_s()
    return rows


def _multichannel_rows(quick):
    """J actuators x K sensors x H harmonics in one fused loop, beside the same work as J x K separate
    single-channel loops (each actuator on each sensor alone); the answer check: kernel == twin on a
    short span and the line attenuated at every sensor."""
    from avc.engine.kernel import FORM_OFF, loop_kernel
    from avc.reference import loop_reference

    n = 100_000 if quick else 1_000_000
    rows = []
    for concepts, sensors, n_h, target in ((("c3", "c4"), ("housing",), 1, 5e6),
                                          (("c1_force", "c3", "c4"), ("housing", "dvn4.uz"), 3, None)):
        tiny = _inputs(concepts, 300, "narrowband", n_h=n_h, sensors=sensors)[:4]
        t0 = time.perf_counter()
        loop_kernel(*tiny)
        compile_s = time.perf_counter() - t0
        ref_err = _err(loop_kernel(*tiny), loop_reference(*tiny))
        P, S, Mo, St, _ = _inputs(concepts, n, "narrowband", n_h=n_h, sensors=sensors)
        t_mc, out = _time(lambda: loop_kernel(P, S, Mo, St), 2)
        out0 = loop_kernel(P, S, Mo, St._replace(form=FORM_OFF))
        att = _line_att(out0, out, S)
        singles = []
        for c in concepts:
            for s in sensors:
                Pi, Si, Moi, Sti, _ = _inputs((c,), n, "narrowband", n_h=n_h, sensors=("housing",) if s == "housing"
                                              else ("housing", s))
                if s != "housing":   # the second sensor alone: select its rows
                    Pi = Pi._replace(ce=np.ascontiguousarray(Pi.ce[1:]), deu=np.ascontiguousarray(Pi.deu[1:]),
                                     ded=np.ascontiguousarray(Pi.ded[1:]))
                    Moi = Moi._replace(g_re=np.ascontiguousarray(Moi.g_re[1:]),
                                       g_im=np.ascontiguousarray(Moi.g_im[1:]), shat=Moi.shat[1:])
                    Si = Si._replace(m2=np.zeros((0, 1)))
                singles.append((Pi, Si, Moi, Sti))
        t_sep = 0.0
        for args in singles:
            loop_kernel(*args)
            t, _ = _time(lambda: loop_kernel(*args), 1)
            t_sep += t
        sps = n / t_mc
        J, K = len(concepts), len(sensors)
        row = dict(name=f"multichannel narrowband J={J} ({'+'.join(concepts)}), K={K} ({','.join(sensors)}), "
                        f"H={n_h}, rotor 75 modes",
                   samples_per_s=sps, realtime_factor=sps / FS,
                   baseline=f"{J * K} separate single-channel loops (same samples)",
                   baseline_samples_per_s=n / t_sep, ratio=t_sep / t_mc, compile_s=compile_s,
                   ok=bool(ref_err < 1e-12 and att > 20.0), attenuation_db=att, ref_err=ref_err,
                   macs_per_sample=macs_per_sample(P.a.shape[1], "narrowband", J, K, n_h=n_h, n_te=n_h))
        if target:
            row.update(target_samples_per_s=target, meets_target=bool(sps >= target))
        rows.append(row)
    return rows


def _library_plants():
    """(label, plant, tone Hz, disturbance amplitude) of the library rows: a user plant given as a
    python-control system (2 modes) and the 75-mode rotor (concept 4) through avc.rotor_plant."""
    import control

    import avc

    fs = 20_000.0
    w1, w2, z = 2 * np.pi * 120.0, 2 * np.pi * 410.0, 0.04
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag([w1 ** 2, w2 ** 2]), -np.diag([2 * z * w1, 2 * z * w2])]])
    sys = control.ss(A, [[0, 0], [0, 0], [1.0, 0.3], [0.4, 1.0]], [[1e3, -7e2, 0, 0]], [[0, 0]])
    t0 = time.perf_counter()
    user = avc.Plant.from_statespace(sys, fs_hz=fs, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    setup_s = time.perf_counter() - t0
    return [("a python-control 2-mode plant", user, 230.0, 1.0, setup_s),
            ("the rotor, concept 4 (avc.rotor_plant)", avc.rotor_plant(avc.load_scenario(), "c4"), MESH_HZ, 1e-6,
             None)]


def _interleaved(repeat, *fns):
    """(min, median) seconds of each fn, timed in turn ``repeat`` times (alternating, so that a
    drift of the machine's speed falls on both alike), the garbage collector off. Each result is
    kept until the next call of its fn returns, as ``run = avc.fxlms(...)`` in a user's loop does:
    freeing it just before the call hands its pages back to the OS (glibc trims the heap) and the
    call then faults them in again, +1.4 ms on the 2-mode plant's call (measured; with
    MALLOC_TRIM_THRESHOLD_ and MALLOC_MMAP_THRESHOLD_ raised the difference goes)."""
    ts = [[] for _ in fns]
    out = [None] * len(fns)
    gc.disable()
    try:
        for _ in range(repeat):
            for i, fn in enumerate(fns):
                t = time.perf_counter()
                out[i] = fn()
                ts[i].append(time.perf_counter() - t)
    finally:
        gc.enable()
    return [(min(t), float(np.median(t))) for t in ts], out


def _rotation_row(quick):
    """The tones' cos/sin rotated at the constant speed (LoopSettings.phase_step, what the engine runs on a
    ramp phase) against math.cos/sin every sample (phase_step = 0), narrowband on the 75-mode rotor, the two
    timed in turn (medians). Answers: (1) the rotated cos/sin, read out of the kernel through a probe plant
    (one block with A = 0 and unit tone gains: e(n + 1) = cos, sin of order_0 phi(n)), against the exact
    phasor within the rotation's round-off; (2) the two rotor loops' error records agree within what that
    round-off can move them (:func:`_phasor_error_bound`, :func:`_loop_tolerance`)."""
    from avc.engine.kernel import loop_kernel

    n = 200_000 if quick else 1_000_000
    P, S, Mo, St, _ = _inputs(("c3",), n, "narrowband")
    lib = St._replace(phase_step=0.0)
    loop_kernel(P, S, Mo, St)
    ((_, t_rot), (_, t_lib)), (o_rot, o_lib) = _interleaved(5 if quick else 9, lambda: loop_kernel(P, S, Mo, St),
                                                            lambda: loop_kernel(P, S, Mo, lib))
    phasor_err, phasor_bound = _probe_phasor(P, S, Mo, St)
    err = float(np.max(np.abs(o_rot.error - o_lib.error)) / np.max(np.abs(o_lib.error)))
    tol = _loop_tolerance(P, S, Mo, lib, o_lib, phasor_bound)
    return dict(name="tones' cos/sin rotated at a constant speed, narrowband, rotor c3, 75 modes",
                samples_per_s=n / t_rot, realtime_factor=n / t_rot / FS,
                baseline="math.cos/sin every sample (phase_step = 0)", baseline_samples_per_s=n / t_lib,
                ratio=t_lib / t_rot, compile_s=0.0,
                ok=bool(St.phase_step > 0 and 0 < phasor_err <= phasor_bound and err <= tol),
                macs_per_sample=macs_per_sample(P.a.shape[1], "narrowband"), phasor_err=phasor_err,
                phasor_bound=phasor_bound, rotation_err=err, rotation_tol=tol, n_samples=n)


def _phasor_error_bound(phase, step, order):
    """How far the kernel's rotated (cos, sin) may lie from the exact phasor of order ``order``: each
    rotation adds at most 4 eps (two products and a sum per component), over at most PHASOR_RESYNC - 1
    steps since the last resync from the phase, plus ``order`` times the phase's own deviation from the
    ramp ``step`` within a resync window (the rotation follows the ramp, the exact phasor the samples),
    plus the rounding of the phasor's argument order phi(n) (eps order |phi|, at the resync and here)."""
    from avc.engine.records import PHASOR_RESYNC

    eps = np.finfo(float).eps
    idx = np.arange(len(phase))
    k = idx % PHASOR_RESYNC
    ramp_dev = float(np.max(np.abs(phase - phase[idx - k] - k * step)))
    return 4.0 * eps * (PHASOR_RESYNC - 1) + abs(order) * (ramp_dev + 2.0 * eps * float(np.max(np.abs(phase))))


def _probe_phasor(P, S, Mo, St):
    """(max error, bound): the rotated cos/sin as the kernel computes them, against cos/sin(order phi(n))."""
    from avc.engine.kernel import FORM_OFF, loop_kernel

    tone = np.zeros((1, 4, 1))
    tone[0, 0, 0], tone[0, 3, 0] = 1.0, -1.0          # s0 += cos, s1 += sin (Re and Im of 1 and -j)
    ce = np.zeros((2, 2, 1))
    ce[0, 0, 0] = ce[1, 1, 0] = 1.0                   # e_0 = s0, e_1 = s1
    probe = P._replace(a=np.zeros((4, 1)), bu=np.zeros((1, 2, 1)), bd=np.zeros((P.bd.shape[0], 2, 1)), ce=ce,
                       deu=np.zeros((2, 1)), ded=np.zeros((2, P.ded.shape[1])), cx=np.zeros((1, 2, 1)),
                       dxu=np.zeros((1, 1)), dxd=np.zeros((1, P.dxd.shape[1])), tone=tone,
                       tone_order=P.tone_order[:1].copy(), tone_grid=np.zeros((1, 0, 4, 1)))
    n = len(S.phase)
    sig = S._replace(d=np.zeros_like(S.d), m2=np.zeros((0, 2)), v=np.zeros((0, 1)))
    mo = Mo._replace(g_re=np.zeros((2, 1) + Mo.g_re.shape[2:]), g_im=np.zeros((2, 1) + Mo.g_im.shape[2:]),
                     shat=np.zeros((2, 1, Mo.shat.shape[2])), w0=Mo.w0[:1])
    st = St._replace(form=FORM_OFF, n_tail=0, leak=np.ones(1), f_sat=np.full(1, math.inf), kp=np.zeros(1),
                     s_lo=np.full(1, -math.inf), s_hi=np.full(1, math.inf), e_lim=1e300, u_lim=1e300)
    tail = loop_kernel(probe, sig, mo, st).tail_physical_error   # (n, 2): e(n) = (cos, sin) of phi(n - 1)
    q = float(P.tone_order[0])
    err = max(float(np.max(np.abs(tail[1:, 0] - np.cos(q * S.phase[:n - 1])))),
              float(np.max(np.abs(tail[1:, 1] - np.sin(q * S.phase[:n - 1])))))
    return err, _phasor_error_bound(S.phase, St.phase_step, q)


def _loop_tolerance(P, S, Mo, lib, o_lib, phasor_bound):
    """The largest relative difference the rotation's round-off can make in the error record: at every
    sample it moves the tones' (cos, sin) by at most ``phasor_bound``, and what such a change does to the
    record depends on the loop's conditioning (lightly damped modes, the weights' slow dynamics) and
    grows with its length. So the exact loop ``lib`` is run again over the same length with each
    sample's phasor turned by ``phasor_bound`` in a seeded random direction (the phase moved by
    +-phasor_bound / order): its change of the record, times 2, is the tolerance. (The rotation's own
    difference lies ~10x below it at 2e5 and 1e6 samples: its error is the phase's smooth deviation
    from the ramp, not a fresh one every sample.)"""
    from avc.engine.kernel import loop_kernel

    signs = np.random.default_rng(21).choice([-1.0, 1.0], len(S.phase))
    moved = loop_kernel(P, S._replace(phase=S.phase + phasor_bound / float(P.tone_order[0]) * signs), Mo, lib)
    return 2.0 * float(np.max(np.abs(moved.error - o_lib.error)) / np.max(np.abs(o_lib.error)))


def _library_row(quick, label, plant, f0, amp, setup_s):
    """avc.fxlms on ``plant`` (narrowband, a 2 s run at 20 kHz) against the fused loop alone on the
    very arguments that call hands it (captured from the call): the library's overhead (validation, the
    drive, the divergence guard from the samples, the run's record; the paths, bound and loop arrays are
    kept on the plant after its first run of these settings) as a ratio of the medians of
    ``repeat`` calls each, the kernel and the call timed in turn (the ratio of the minima beside), with the
    garbage collector off.
    Beside it: the first call on a fresh copy of the plant (nothing kept on it yet) and a call that also
    asks for the attenuation (which runs the reference pass, a second loop). Answer: the line > 60 dB
    down, and the captured kernel call gives the run's error bit for bit."""
    import dataclasses

    import avc
    import avc.engine.loop as engine_loop

    fs = plant.fs_hz
    n = int(2 * fs)
    d = amp * np.cos(2 * np.pi * f0 * np.arange(n) / fs)
    repeat = 7 if quick else 41

    def call(p=plant):
        return avc.fxlms(p, disturbance=d, form="narrowband", frequencies_hz=[f0])

    captured = []
    k0 = engine_loop.loop_kernel

    def capture(*a):
        captured.append(a)
        return k0(*a)

    engine_loop.loop_kernel = capture
    try:
        run = call()
    finally:
        engine_loop.loop_kernel = k0
    args = captured[0]
    ok_args = len(captured) == 1 and np.array_equal(k0(*args).error[:len(run.error)], run.error)

    (k_t, api_t), (_, run) = _interleaved(repeat, lambda: k0(*args), call)
    (fresh_t, att_t), (_, att) = _interleaved(repeat, lambda: call(dataclasses.replace(plant)),
                                              lambda: call().attenuation_db[0])
    t_kernel, t_api, t_fresh, t_att = k_t[1], api_t[1], fresh_t[1], att_t[1]       # medians
    return dict(name=f"library: avc.fxlms on {label} (narrowband, 2 s run)",
                samples_per_s=n / t_api, realtime_factor=n / t_api / fs, baseline="the fused loop alone (same call)",
                baseline_samples_per_s=n / t_kernel, ratio=t_api / t_kernel, compile_s=0.0,
                ok=bool(ok_args and att is not None and att > 60.0), overhead_vs_kernel=t_api / t_kernel - 1.0,
                target_overhead=0.10, meets_target=bool(t_api / t_kernel - 1.0 <= 0.10),
                overhead_of_minima=api_t[0] / k_t[0] - 1.0,
                kernel_s=t_kernel, call_s=t_api, first_call_on_new_plant_s=t_fresh, call_with_attenuation_s=t_att,
                plant_from_statespace_s=setup_s, attenuation_db=att, n_samples=n)


def _describe(r) -> str:
    return (f"{r['name']}\n    {r['samples_per_s']:.3g} samples/s ({r['realtime_factor']:.0f}x real time), "
            f"{r['baseline']}: {r['baseline_samples_per_s']:.3g} samples/s, ratio {r['ratio']:.2f}x, "
            f"compile/first call {r['compile_s']:.2f} s, {r.get('macs_per_sample', 0)} MAC/sample, "
            f"ok={r['ok']}" + (f", meets target={r['meets_target']}" if "meets_target" in r else "")
            + (f", cold compile (empty cache) {r['compile_cold_s']:.2f} s" if "compile_cold_s" in r else "")
            + (_library_text(r) if "overhead_vs_kernel" in r else ""))


def _library_text(r) -> str:
    return (f"\n    overhead {100 * r['overhead_vs_kernel']:.1f} % of medians, "
            f"{100 * r['overhead_of_minima']:.1f} % of minima (target <= 10 %): kernel {1e3 * r['kernel_s']:.2f} ms, "
            f"call {1e3 * r['call_s']:.2f} ms, first call on a new plant {1e3 * r['first_call_on_new_plant_s']:.2f} ms, "
            f"call + attenuation {1e3 * r['call_with_attenuation_s']:.2f} ms")


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
