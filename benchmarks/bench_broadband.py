"""Benchmark: broadband FIR FxLMS (avc/engine/broadband.py) on the 75-mode rotor, L = 32 and 256 taps,
one actuator (c1_force) and two (c3+c4), on a white reference: the fused loop with the exact model (the
filtered reference made before the loop by the path's recursion, avc/engine/filtered.py, timed apart)
and with a 64-tap truncated model filtered inside the loop, beside the same loop as a plain numpy
per-sample loop. Every row checks its answer: the kernel against the numpy loop on the numpy loop's
samples (1e-9 of the peak error).

    python benchmarks/bench_broadband.py [--json] [--quick]

Targets (one core): FIR L = 32 with a truncated model >= 6e6 samples/s on one actuator (the tonal
form's target, issue 23).

Outside libraries: adafilt (``pip install -e '.[bench]'``) runs filtered-x LMS with FIR secondary
paths (its ``LMSFilter(x, d, sec_path_coeff, sec_path_est)``, e = d - S y), so its row runs the
one-actuator L = 32 loop with the rotor's path as its impulse response, long enough to be exact over
the samples timed, and checks adafilt's error against the fused loop's (1e-9 of the peak). padasip's
filters adapt on their own output error (no secondary path between the filter and the error), so it
cannot run this loop; its row says so.
"""
from __future__ import annotations

import math
import time

import numpy as np

from benchmarks._common import best_time as _time

FS = 20_000.0
M_TRUNC = 64




def _inputs(concept, n, taps, model, seed=0):
    """(arrays, signals, loop model, settings, x, d) of a broadband rotor run as avc.engine.broadband builds it."""
    import avc
    from avc.engine.arrays import loop_arrays
    from avc.engine.filtered import filtered_reference
    from avc.engine.kernel import FORM_FIR, LoopModel, LoopSettings, LoopSignals
    from avc.engine.paths import impulse_responses

    p = avc.rotor_plant(avc.load_scenario(), concept)
    J, K = len(p.actuator_inputs), len(p.error_outputs)
    arr = loop_arrays(p)
    x = 1e-6 * np.random.default_rng(seed).standard_normal(n)      # TE-like [m]
    d = x[:, None].copy()
    if model == "exact":
        rhat, shat = filtered_reference(arr, x, 1), np.zeros((K, J, 1))
    else:
        rhat, shat = np.zeros((0, 0, 0)), np.array(impulse_responses(p, M_TRUNC, 1), order="C")
    # a step far below any bound of this plant: the answer check compares trajectories, not convergence
    mu = 1e11
    S = LoopSignals(d=d, phase=np.zeros(n), harm=np.zeros(0), xref=x, m1=np.zeros((1, 0)), m2=np.zeros((0, K)),
                    v=np.zeros((0, J)), rhat=rhat)
    Mo = LoopModel(g_re=np.zeros((K, J, 0, 1)), g_im=np.zeros((K, J, 0, 1)), shat=shat, w0=np.zeros((J, taps)))
    St = LoopSettings(form=FORM_FIR, taps=taps, normalized=False, shat_fir=True, id_mode=0, n_on=0,
                      n_tail=max(n - 4000, 0), dec=max(n // 2000, 1), lc_block=100, w_dec=0, delay=1, mu=mu,
                      leak=np.ones(J), eps=1.0, mu_id=0.0, mu_online=0.0, f_sat=np.full(J, math.inf), e_lim=1e6,
                      u_lim=1e12, v_lim=False, kp=np.zeros(J), s_lo=np.full(J, -math.inf), s_hi=np.full(J, math.inf))
    return arr, S, Mo, St, x, d


def numpy_loop(P, x, d, r_model, shat, taps, mu, n):
    """The broadband FIR loop as plain numpy, one sample at a time (vectorised over blocks and taps):
    plant step, one-sample delay, u_j = w_j . x, w_j -= mu sum_k e_k r_kj. ``r_model`` (K, J, N) given
    (exact) or None (``shat`` filters x). Returns the error (n, K)."""
    a, bu, ce = P.a, P.bu, P.ce
    J, K = bu.shape[0], ce.shape[0]
    s0, s1 = np.zeros(a.shape[1]), np.zeros(a.shape[1])
    w = np.zeros((J, taps))
    M = shat.shape[2]
    xb = np.zeros(max(taps, M))
    rb = np.zeros((K, J, taps))
    f = np.zeros(J)
    e_out = np.zeros((n, K))
    for i in range(n):
        e = ce[:, 0] @ s0 + ce[:, 1] @ s1 + P.ded[:, 0] * d[i, 0] + P.deu @ f
        q0 = a[0] * s0 + a[1] * s1 + bu[:, 0].T @ f + P.bd[0, 0] * d[i, 0]
        s1 = a[2] * s0 + a[3] * s1 + bu[:, 1].T @ f + P.bd[0, 1] * d[i, 0]
        s0 = q0
        xb = np.roll(xb, 1)
        xb[0] = x[i]
        rb = np.roll(rb, 1, axis=2)
        rb[:, :, 0] = r_model[:, :, i] if r_model is not None else shat @ xb[:M]
        u = w @ xb[:taps]
        w = w - mu * np.einsum("k,kjl->jl", e, rb)
        f = u
        e_out[i] = e
    return e_out


def run(quick: bool = False) -> list:
    from avc.engine.filtered import filtered_reference
    from avc.engine.kernel import loop_kernel

    n = 100_000 if quick else 1_000_000
    n_np = 400 if quick else 2000
    rows = []
    for concept, J in (("c1_force", 1), ("c3+c4", 2)):
        for taps in (32, 256):
            for model in ("exact", "truncated"):
                arr, S, Mo, St, x, d = _inputs(concept, n, taps, model)
                t0 = time.perf_counter()
                loop_kernel(arr, S, Mo, St)
                compile_s = time.perf_counter() - t0
                t_loop, rec = _time(lambda: loop_kernel(arr, S, Mo, St))
                t_filt = 0.0
                if model == "exact":
                    t_filt, _ = _time(lambda: filtered_reference(arr, x, 1))
                arr_s, S_s, Mo_s, St_s, x_s, d_s = _inputs(concept, n_np, taps, model)
                St_s = St_s._replace(dec=1, n_tail=n_np)
                short = loop_kernel(arr_s, S_s, Mo_s, St_s)
                t_np, e_np = _time(lambda: numpy_loop(arr_s, x_s, d_s, S_s.rhat if model == "exact" else None,
                                                      Mo_s.shat, taps, St_s.mu, n_np), repeat=1)
                err = float(np.max(np.abs(short.error[:n_np] - e_np)) / max(float(np.max(np.abs(e_np))), 1e-300))
                rate = n / (t_loop + t_filt)
                rows.append(dict(
                    name=f"broadband FIR L={taps}, J={J} ({concept}), {model} model"
                         + (f" ({M_TRUNC} taps)" if model == "truncated" else " (filtered before the loop)"),
                    samples_per_s=rate, baseline="numpy per-sample loop", baseline_samples_per_s=n_np / t_np,
                    ratio=rate / (n_np / t_np), compile_s=compile_s, ok=bool(err < 1e-9 and not rec.diverged),
                    loop_samples_per_s=n / t_loop, filtered_reference_s=t_filt, max_rel_vs_numpy=err,
                    meets_target=None if (taps, J, model) != (32, 1, "truncated") else bool(rate >= 6e6)))
    rows.append(_adafilt_row(n_np))
    rows.append(dict(name="broadband FIR with padasip", ok=True, samples_per_s=None, baseline=None,
                     baseline_samples_per_s=None, ratio=None, compile_s=0.0,
                     skipped="padasip's filters adapt on their own output error: no filtered-x form"))
    return rows


def _adafilt_row(n_np: int) -> dict:
    """adafilt's sample-wise LMSFilter as filtered-x LMS on the c1_force rotor path (an impulse response of
    n_np taps: exact over n_np samples), beside the fused loop on the same samples and the same d."""
    try:
        import adafilt
    except ImportError:
        return dict(name="broadband FIR with adafilt", skipped="adafilt is not installed (pip install -e '.[bench]')",
                    ok=True, samples_per_s=None, baseline=None, baseline_samples_per_s=None, ratio=None,
                    compile_s=0.0)
    import avc
    from avc.engine.kernel import loop_kernel
    from avc.engine.paths import impulse_responses

    taps = 32
    arr, S, Mo, St, x, d = _inputs("c1_force", n_np, taps, "exact")
    St = St._replace(dec=1, n_tail=n_np)
    d_sensor = np.asarray(loop_kernel(arr, S, Mo, St._replace(mu=0.0)).error[:n_np, 0])   # the uncontrolled error
    t_ours, rec = _time(lambda: loop_kernel(arr, S, Mo, St))
    s_fir = np.asarray(impulse_responses(avc.rotor_plant(avc.load_scenario(), "c1_force"), n_np, 1))[0, 0]

    def run_adafilt():   # its convention e = d - S y: y = -u and w = -(the fused loop's weights)
        filt = adafilt.LMSFilter(taps, stepsize=St.mu, leakage=1, normalized=False)
        return filt(x, d_sensor, sec_path_coeff=s_fir, sec_path_est=s_fir)[2]
    t_ada, e_ada = _time(run_adafilt, repeat=1)
    e_ours = np.asarray(rec.error[:n_np, 0])
    err = float(np.max(np.abs(e_ada - e_ours)) / max(float(np.max(np.abs(e_ours))), 1e-300))
    return dict(name=f"broadband FIR L={taps}, J=1 (c1_force), exact model, beside adafilt's LMSFilter (the path "
                     f"as {n_np} FIR taps)",
                samples_per_s=n_np / t_ours, baseline="adafilt LMSFilter", baseline_samples_per_s=n_np / t_ada,
                ratio=t_ada / t_ours, compile_s=0.0, ok=bool(err < 1e-9), loop_samples_per_s=n_np / t_ours,
                filtered_reference_s=0.0, max_rel_vs_numpy=err, meets_target=None)


def _describe(r) -> str:
    if r.get("skipped"):
        return f"{r['name']}: skipped ({r['skipped']})"
    if r["baseline"] == "adafilt LMSFilter":
        return (f"{r['name']}\n    {r['samples_per_s']:.3g} samples/s (the fused loop on the same short run); "
                f"adafilt {r['baseline_samples_per_s']:.3g}; ratio {r['ratio']:.0f}x; vs adafilt "
                f"{r['max_rel_vs_numpy']:.1e}; ok={r['ok']}")
    return (f"{r['name']}\n    {r['samples_per_s']:.3g} samples/s (loop {r['loop_samples_per_s']:.3g}, filtered "
            f"reference {r['filtered_reference_s']:.3f} s); numpy {r['baseline_samples_per_s']:.3g}; ratio "
            f"{r['ratio']:.0f}x; compile {r['compile_s']:.1f} s; vs numpy {r['max_rel_vs_numpy']:.1e}; ok={r['ok']}"
            + ("" if r["meets_target"] is None else f", meets 6e6 target={r['meets_target']}"))


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
