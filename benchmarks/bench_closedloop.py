"""Benchmark: the numba FxLMS closed loop on the 75-mode rotor plant (and a truncated one), against
the same loop as a plain numpy per-sample loop and the open-loop plant through
``control.forced_response``, in one run. Every case checks its answer.

    python benchmarks/bench_closedloop.py [--json] [--quick]

Targets (one core): narrowband FxLMS (1 harmonic, Shat a complex gain) >= 3e6 samples/s; FIR FxLMS
L = 32 with a 64-tap FIR Shat >= 2e6 samples/s; both >= 50x the numpy loop.
"""
from __future__ import annotations

import math
import time

import numpy as np

FS = 20_000.0
MESH_HZ = 300.0


def _plant(cutoff_hz=None):
    from plant.discrete import discretize

    try:
        from avc.scenario import load_scenario
        from plant.rotor import modal_plant

        p = modal_plant(load_scenario().rotor, "c3")
        name = "rotor c3"
    except Exception:  # pragma: no cover - before the rotor plant existed
        from plant.discrete import synthetic_plant

        p = synthetic_plant(n_modes=75, f_max_hz=10_000.0, f_min_hz=20.0, seed=0)
        name = "synthetic 75-mode"
    return discretize(p, FS, cutoff_hz=cutoff_hz), name


def macs_per_sample(n_modes: int, form: str, taps: int = 32, m: int = 64, n_h: int = 1, n_te: int = 1) -> int:
    """Multiply-adds per sample: plant 11 per mode (2 output acc, 1 actuator displacement, 2 modal
    input, 3 + 3 state update) + 4 per mode per exact TE tone (2 + 2 increments) + 4 feedthrough;
    narrowband per harmonic: 2 output, 4 filtered reference, 2 norm, 4 update; FIR: L output,
    M filtered reference, 2L update."""
    plant = (11 + 4 * n_te) * n_modes + 4
    ctrl = 12 * n_h if form == "narrowband" else taps + m + 2 * taps
    return plant + ctrl


def _args(lp, exc, form, n_h=1, taps=32, m=64, mu=None, dp=None):
    """Kernel arguments for a run with exact Shat (gain, or 64-tap FIR)."""
    from avc import closedloop as CL
    from controllers.fxlms import fir_matching

    N = exc.n_samples
    harm = np.arange(1, n_h + 1, dtype=float)
    om = 2 * np.pi * harm * MESH_HZ / FS
    # secondary path at the lines from the loop plant's own impulse response (long) -> exact gains
    ir = CL.impulse_response(lp, 1 << 15, 1)
    g = np.exp(-1j * np.outer(om, np.arange(len(ir)))) @ ir
    if form == "narrowband":
        shat = np.zeros(1)
        fm, L, sh_mode = CL.FORM_NB, 1, 0
        w0 = np.zeros(2 * n_h)
        mu = mu if mu is not None else 0.3 * 2 * 0.1 / np.max(np.abs(g)) ** 2
    else:
        shat = fir_matching(ir, m, om, g)
        fm, L, sh_mode = CL.FORM_FIR, taps, 1
        w0 = np.zeros(taps)
        mu = mu if mu is not None else 0.3 * 0.1 / (taps * np.max(np.abs(g)) ** 2)
    n_tail = max(N - 4000, 0)
    ip = np.array([fm, L, 0, sh_mode, 0, 0, n_tail, max(N // 2000, 1), 100, 1, len(shat)], dtype=np.int64)
    fp = np.array([mu, 0.0, 1e-12, 0.0, math.inf, 1e6, 1e12])
    phase = exc.teeth * exc.shaft_phase_rad
    # the production path: the TE entered exactly as continuous tones (avc.closedloop.exact_te_plant)
    P, dsc = CL.exact_te_plant(lp, dp, exc) if dp is not None else (lp.P, lp.dsc)
    return (P, dsc, exc.te_m, phase, harm, np.ascontiguousarray(g.real), np.ascontiguousarray(g.imag),
            shat, w0, np.zeros((1, 0)), np.zeros(0), np.zeros(0), ip, fp)


def numpy_loop(P, dsc, te, phase, harm, g_re, g_im, shat, w0, m1, m2, v, ip, fp):
    """The same loop as plain numpy, one sample at a time (vectorised over modes and taps only);
    no noise/identification/saturation paths. Returns (tail_e, w)."""
    a11, a12, a21, a22, g1, g2, bte, bac, hq, hqd, cx = P[:11]
    nte = int(dsc[4]) if len(dsc) > 4 else 0
    hte = np.asarray(dsc[5:5 + nte])
    TQ = [P[11 + 4 * h:15 + 4 * h] for h in range(nte)]
    form, L, _, _, _, _, n_tail, *_ = ip
    mu = fp[0]
    N = len(te)
    q = np.zeros(P.shape[1])
    qd = np.zeros(P.shape[1])
    w = w0.copy()
    M = len(shat)
    xb = np.zeros(max(L, M))
    rb = np.zeros(L)
    f_prev = 0.0
    tail = np.zeros(N - n_tail)
    nh = len(harm)
    for n in range(N):
        f = f_prev
        e = dsc[0] * te[n] + dsc[1] * f + hq @ q + hqd @ qd
        um = bte * te[n] + bac * f
        q, qd = a11 * q + a12 * qd + g1 * um, a21 * q + a22 * qd + g2 * um
        for h in range(nte):
            c, s_ = math.cos(hte[h] * phase[n]), math.sin(hte[h] * phase[n])
            q = q + TQ[h][0] * c - TQ[h][1] * s_
            qd = qd + TQ[h][2] * c - TQ[h][3] * s_
        if form == 1:
            c = np.cos(harm * phase[n])
            s = np.sin(harm * phase[n])
            u = w[:nh] @ c + w[nh:] @ s
            rc = g_re * c - g_im * s
            rs = g_im * c + g_re * s
            w = np.concatenate([w[:nh] - mu * e * rc, w[nh:] - mu * e * rs])
        else:
            xb = np.roll(xb, 1)
            xb[0] = np.sum(np.cos(harm * phase[n]))
            rb = np.roll(rb, 1)
            rb[0] = shat @ xb[:M]
            u = w @ xb[:L]
            w = w - mu * e * rb
        f_prev = u
        if n >= n_tail:
            tail[n - n_tail] = e
    return tail, w


def _time(fn, repeat=3):
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def cold_compile_s() -> float:
    """Compile time of the closed-loop kernel with an empty numba cache (a fresh process)."""
    import os
    import subprocess
    import sys
    import tempfile

    code = ("import time, numpy as np; t = time.perf_counter(); import avc.closedloop as CL; "
            "from plant.discrete import discretize, synthetic_plant; from plant.excitation import mesh_excitation; "
            "from controllers.fxlms import FxLMSConfig; t1 = time.perf_counter(); "
            "dp = discretize(synthetic_plant()); exc = mesh_excitation(20000.0, 0.01, mesh_hz=300.0); "
            "CL.run_closed_loop(dp, exc, FxLMSConfig(mu=1e-4), tail_s=0.002, check_stability=False); "
            "print(time.perf_counter() - t1)")
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def run(quick: bool = False) -> list:
    import control

    from avc import closedloop as CL
    from plant.excitation import mesh_excitation

    n_fast = 200_000 if quick else 2_000_000
    n_slow = 4_000 if quick else 20_000
    rows = []
    full, pname = _plant()
    trunc, _ = _plant(cutoff_hz=FS / 2)
    exc_fast = mesh_excitation(FS, n_fast / FS, mesh_hz=MESH_HZ)
    exc_slow = mesh_excitation(FS, n_slow / FS, mesh_hz=MESH_HZ)
    exc_tiny = mesh_excitation(FS, 300 / FS, mesh_hz=MESH_HZ)
    for dp, label in ((full, f"{pname}, {full.n_modes} modes"), (trunc, f"{pname} truncated < fs/2 "
                                                                     f"({trunc.n_modes} modes + static)")):
        lp = CL.loop_plant(dp)
        for form in ("narrowband", "fir"):
            args_tiny = _args(lp, exc_tiny, form, dp=dp)
            # compile (or load from cache) on the first call, timed apart
            t0 = time.perf_counter()
            CL._closed_loop_kernel(*args_tiny)
            compile_s = time.perf_counter() - t0
            # correctness 1: kernel == plain-Python reference on a short span
            fast = CL._closed_loop_kernel(*args_tiny)
            slow = CL.closed_loop_reference(*args_tiny)
            ref_err = max(float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)), initial=0.0))
                          / max(1.0, float(np.max(np.abs(np.asarray(b, float)), initial=0.0))) for a, b in zip(fast, slow))
            args = _args(lp, exc_fast, form, dp=dp)
            t_fast, out = _time(lambda: CL._closed_loop_kernel(*args), 2 if quick else 3)
            # correctness 2: attenuation reached at the line
            tail_e = out[4]
            ph = args[3][-len(tail_e):]
            d_args = list(args)
            ip0 = d_args[12].copy()
            ip0[0] = CL.FORM_OFF
            d_args[12] = ip0
            d_tail = CL._closed_loop_kernel(*d_args)[4]
            nw = CL._tail_window(len(tail_e), FS, MESH_HZ)
            att = float(20 * np.log10(abs(CL.line_amplitudes(d_tail[-nw:], ph[-nw:], [1])[0])
                                      / max(abs(CL.line_amplitudes(tail_e[-nw:], ph[-nw:], [1])[0]), 1e-300)))
            # baseline: numpy per-sample loop, same algorithm, checked against the kernel on its span
            args_s = _args(lp, exc_slow, form, mu=args[13][0], dp=dp)
            t_np, (np_tail, np_w) = _time(lambda: numpy_loop(*args_s), 1)
            k_out = CL._closed_loop_kernel(*args_s)
            # relative to the uncontrolled disturbance (the converged tail itself is at round-off)
            np_err = float(np.max(np.abs(np_tail - k_out[4])) / max(np.max(np.abs(d_tail)), 1e-300))
            sps = n_fast / t_fast
            sps_np = n_slow / t_np
            target = 3e6 if form == "narrowband" else 2e6
            ok = bool(ref_err < 1e-12 and np_err < 1e-9 and att > 40.0)
            rows.append(dict(
                name=f"closed loop {form} ({'1 harmonic, Shat gain' if form == 'narrowband' else 'L=32, 64-tap FIR Shat'}), {label}",
                samples_per_s=sps, realtime_factor=sps / FS, baseline="numpy per-sample loop",
                baseline_samples_per_s=sps_np, ratio=sps / sps_np, compile_s=compile_s, ok=ok,
                target_samples_per_s=target, meets_target=bool(sps >= target and sps / sps_np >= 50),
                macs_per_sample=macs_per_sample(dp.n_modes, form, n_te=1), attenuation_db=att,
                ref_err=ref_err, numpy_err=np_err, n_modes=dp.n_modes, n_samples=n_fast))
    # open-loop plant alone: the kernel (controller off) vs control.forced_response
    dp = full
    lp = CL.loop_plant(dp)
    args = list(_args(lp, exc_fast, "narrowband"))   # ZOH TE: the discretisation control.forced_response uses
    ip0 = args[12].copy()
    ip0[0] = CL.FORM_OFF
    args[12] = ip0
    t_ol, out = _time(lambda: CL._closed_loop_kernel(*args), 2)
    A, B, C, D = dp.state_space_matrices("acc")
    sysd = control.ss(A, B[:, [0]], C[[0]], D[[0]][:, [0]], 1 / FS)
    n_ctl = n_slow * 5
    t0 = time.perf_counter()
    resp = control.forced_response(sysd, T=np.arange(n_ctl) / FS, U=exc_fast.te_m[:n_ctl])
    t_ctl = time.perf_counter() - t0
    args_c = list(args)
    ip1 = ip0.copy()
    ip1[7] = 1  # record every sample
    ip1[6] = 0
    args_c[12] = ip1
    args_c[2] = exc_fast.te_m[:n_ctl].copy()
    args_c[3] = args[3][:n_ctl].copy()
    y_k = CL._closed_loop_kernel(*args_c)[1][:n_ctl]
    y_c = np.asarray(resp.outputs).ravel()
    err = float(np.max(np.abs(y_k - y_c)) / np.max(np.abs(y_c)))
    rows.append(dict(name=f"open-loop plant alone ({dp.n_modes} modes, numba kernel, controller off)",
                     samples_per_s=n_fast / t_ol, realtime_factor=n_fast / t_ol / FS,
                     baseline="control.forced_response (discrete ss)", baseline_samples_per_s=n_ctl / t_ctl,
                     ratio=(n_fast / t_ol) / (n_ctl / t_ctl), compile_s=0.0, ok=bool(err < 1e-9),
                     macs_per_sample=11 * dp.n_modes + 4, forced_response_err=err, n_modes=dp.n_modes))
    if not quick:
        rows[0]["compile_cold_s"] = cold_compile_s()
    return rows


def _describe(r) -> str:
    return (f"{r['name']}\n    {r['samples_per_s']:.3g} samples/s ({r['realtime_factor']:.0f}x real time), "
            f"{r['baseline']}: {r['baseline_samples_per_s']:.3g} samples/s, ratio {r['ratio']:.0f}x, "
            f"compile/first call {r['compile_s']:.2f} s, {r.get('macs_per_sample', 0)} MAC/sample, "
            f"ok={r['ok']}" + (f", meets target={r['meets_target']}" if "meets_target" in r else "")
            + (f", cold compile (empty cache) {r['compile_cold_s']:.2f} s" if "compile_cold_s" in r else ""))


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv)

if __name__ == "__main__":
    raise SystemExit(main())
