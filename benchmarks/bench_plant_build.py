"""Benchmark: building a Plant from a python-control modal state space of 50..2000 states
(Plant.from_statespace), against the former dense path (one eigen-decomposition, inverse and
reconstruction of the whole A, cubic in the state count), in the same run; then a 0.2 s narrowband
FxLMS run on the largest plant.

    python benchmarks/bench_plant_build.py [--json] [--quick]

The model is an FE modal reduction as python-control holds it: x = [q; q'], A = [[0, I], [-W^2, -2 Z W]],
two inputs, two outputs. Each build is checked: its continuous response (``tone_response``) against
the modal sum sum_i phi_out_i phi_in_i / (w_i^2 - w^2 + 2 j z_i w_i w) at 40 frequencies. Linear
algebra on one thread (avc.threads.blas_threads), as the library runs it.
"""
from __future__ import annotations

import time

import numpy as np

FS = 20_000.0


def _modal(n_states, seed=0):
    rng = np.random.default_rng(seed)
    m = n_states // 2
    w = 2 * np.pi * np.sort(rng.uniform(20.0, 9_000.0, m))
    z = rng.uniform(0.005, 0.05, m)
    phi_in, phi_out = rng.standard_normal((m, 2)), rng.standard_normal((2, m))
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-np.diag(w ** 2), -np.diag(2 * z * w)]])
    B = np.vstack([np.zeros((m, 2)), phi_in])
    C = np.hstack([phi_out, np.zeros((2, m))])
    return A, B, C, (w, z, phi_in, phi_out)


def _modal_sum(modes, f_hz):
    w, z, phi_in, phi_out = modes
    om = 2 * np.pi * f_hz[:, None]
    den = w ** 2 - om ** 2 + 2j * z * w * om                         # (n_f, m)
    return np.einsum("om,fm,mi->foi", phi_out, 1.0 / den, phi_in)


def _rel_err(h, ref):
    return float((np.abs(h - ref) / np.abs(ref).max(axis=0, keepdims=True)).max())


def _former_build(build):
    """``build()`` with the whole A decomposed as one coupled set: the realisation as it was."""
    from plant import blockform

    keep = blockform.coupled_components
    blockform.coupled_components = lambda a: [np.arange(a.shape[0])]
    try:
        return build()
    finally:
        blockform.coupled_components = keep


def run(quick: bool = False) -> list:
    import control

    import avc
    from avc.threads import blas_threads

    sizes = (50, 200, 500) if quick else (50, 200, 500, 1000, 2000)
    dense_up_to = sizes[-1]
    f_chk = np.linspace(10.0, 9_500.0, 40)
    rows = []
    with blas_threads(1):
        A, B, C, _ = _modal(4)          # imports (scipy.sparse's graph search) before the timings
        avc.Plant.from_statespace(control.ss(A, B, C, np.zeros((2, 2))), fs_hz=FS)
        for n in sizes:
            A, B, C, modes = _modal(n)
            sys = control.ss(A, B, C, np.zeros((2, 2)))
            def build():
                return avc.Plant.from_statespace(sys, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1],
                                                 error_outputs=[0])
            t = time.perf_counter()
            p = build()
            t_build = time.perf_counter() - t
            err = _rel_err(p.tone_response(f_chk), _modal_sum(modes, f_chk))
            row = {"name": f"Plant.from_statespace, {n} states (modal)", "states": n, "wall_s": t_build,
                   "samples_per_s": n / t_build, "compile_s": 0.0, "max_rel_err_vs_modal_sum": err,
                   "baseline": "former dense eig of the whole A", "baseline_samples_per_s": None,
                   "ratio": None}
            ok = err < 1e-9
            if n <= dense_up_to:
                t = time.perf_counter()
                p_old = _former_build(build)
                t_old = time.perf_counter() - t
                # the same plant: its ZOH response (what the loop runs on) and the block eigenvalues
                e_old = _rel_err(p.frequency_response(f_chk), p_old.frequency_response(f_chk))
                tr_new, tr_old = np.sort(p.a[0] + p.a[3]), np.sort(p_old.a[0] + p_old.a[3])
                ok = ok and e_old < 1e-9 and float(np.max(np.abs(tr_new - tr_old))) < 1e-12
                row.update(baseline_samples_per_s=n / t_old, ratio=t_old / t_build, baseline_wall_s=t_old,
                           max_rel_err_vs_baseline=e_old)
            row["ok"] = bool(ok)
            rows.append(row)
        # a 0.2 s run on the largest plant: the loop and its stability bound on 1000 blocks
        nn = int(0.2 * FS)
        d = np.cos(2 * np.pi * 150.0 * np.arange(nn) / FS)
        avc.fxlms(p, disturbance=d[:64], form="narrowband", frequencies_hz=[150.0])     # numba warm-up
        t = time.perf_counter()
        run_ = avc.fxlms(p, disturbance=d, form="narrowband", frequencies_hz=[150.0])
        att = run_.attenuation_db[0]
        t_run = time.perf_counter() - t
    rows.append({"name": f"fxlms 0.2 s narrowband on the {sizes[-1]}-state plant", "states": sizes[-1],
                 "wall_s": t_run, "samples_per_s": nn / t_run, "compile_s": 0.0, "baseline": "",
                 "baseline_samples_per_s": None, "ratio": None, "attenuation_db": att,
                 "ok": bool(np.isfinite(att) and att > 0 and not run_.diverged)})
    return rows


def _describe(r) -> str:
    base = (f", former dense path {r['baseline_wall_s']:.3f} s (ratio {r['ratio']:.1f}x)"
            if r.get("ratio") else "")
    return f"{r['name']}: {r['wall_s']:.3f} s{base}, ok={r['ok']}"


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
