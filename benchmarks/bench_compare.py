"""Benchmark: ``avc compare`` end to end (the main job: study + report folder), warm, and the share of
its time spent in the simulation kernels (the fused FxLMS loop and the absorber's RK4), measured by
timing every kernel call in the same run. It runs what the command runs (avc.report.compare.compare_report):
the study, one case after the other in one thread, then the report folder with its figures.
The answer is checked: the compare table's c4 force at 300 Hz equals the frequency-domain F_r within 1 %,
and its cross-point equals the concept study's.

    python benchmarks/bench_compare.py [--json] [--quick]

Target: <= 5 s warm on a quiet 2-core machine.
"""
from __future__ import annotations

import tempfile
import time

TARGET_S = 5.0


def run(quick: bool = False) -> list:
    import avc.engine.loop as engine_loop
    import plant._absorber_rotor_kernels as abs_kern
    from avc.report.compare import compare_report
    from avc.scenario import load_scenario
    from avc.studies.compare import run_compare
    from avc.studies.frequency import concept_study, study_on_grid

    scn = load_scenario()
    duration = 0.6 if quick else 2.0
    run_compare(scn, duration_s=0.3)                 # warm: numba caches loaded, modules imported
    spent = {"fxlms loop": 0.0, "absorber RK4": 0.0}

    def timed(fn, key):
        def wrapper(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += time.perf_counter() - t
        return wrapper

    k_loop, k_abs = engine_loop.loop_kernel, abs_kern.rk4_rotor_absorber
    engine_loop.loop_kernel = timed(k_loop, "fxlms loop")
    abs_kern.rk4_rotor_absorber = timed(k_abs, "absorber RK4")
    try:
        last_tick = []
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()      # what avc compare runs: the study, its report drawn alongside
            cmp, _, _ = compare_report(scn, f"{d}/report", progress=lambda label: last_tick.append(time.perf_counter()),
                                       duration_s=duration)
            t2 = time.perf_counter()
        t1 = last_tick[-1]                # the study's last unit done (the report's rest follows)
    finally:
        engine_loop.loop_kernel, abs_kern.rk4_rotor_absorber = k_loop, k_abs
    total = t2 - t0
    kernels = sum(spent.values())
    row = next(r for r in cmp.rows if r["concept"] == "c4" and r["mesh_hz"] == 300.0)
    f_fd = float(study_on_grid(scn, [300.0], concepts=("c4",)).force_n("c4")[0])
    cp = concept_study(scn).crosspoint_hz
    ok = bool(abs(row["force_n"] / f_fd - 1) < 0.01 and abs(cmp.band.crosspoint_hz - cp) < 1e-9)
    return [dict(name=f"compare, end to end (study + report, {duration:g} s per run, warm)",
                 seconds=total, study_s=t1 - t0, report_s=t2 - t1, kernel_s=kernels,
                 kernel_share=kernels / total, fxlms_kernel_s=spent["fxlms loop"],
                 absorber_kernel_s=spent["absorber RK4"], samples_per_s=float("nan"),
                 baseline="the simulation kernels alone", baseline_samples_per_s=float("nan"),
                 ratio=total / max(kernels, 1e-12), compile_s=0.0, ok=ok, target_s=TARGET_S,
                 meets_target=bool(total <= TARGET_S), c4_300_force_vs_fd=row["force_n"] / f_fd)]


def _describe(r) -> str:
    return (f"{r['name']}\n    {r['seconds']:.2f} s (study {r['study_s']:.2f} s, then the report's rest "
            f"{r['report_s']:.2f} s); "
            f"simulation kernels {r['kernel_s']:.2f} s = {100 * r['kernel_share']:.0f} % of it "
            f"(FxLMS loop {r['fxlms_kernel_s']:.2f} s, absorber RK4 {r['absorber_kernel_s']:.2f} s); "
            f"ok={r['ok']}, meets target ({r['target_s']:g} s)={r['meets_target']}")


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv)


if __name__ == "__main__":
    raise SystemExit(main())
