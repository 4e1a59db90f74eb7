"""Benchmark: ``avc sweep`` on 2 local processes and on a 2-worker Dask LocalCluster, against a
serial ``run_case`` loop, in the same run; every parallel row must equal the serial row exactly.

    python benchmarks/bench_sweep.py [--json] [--quick]

Cases: frequency-domain cases on a refined FE mesh (``rotor.element_refinement`` = 16, a few
hundred DOF, ~0.3 s each on one core), so the per-case cost, not process start-up, is measured.
The serial baseline runs in one spawned process with one BLAS thread, like each sweep worker, so the
comparison is core for core and the values can be compared exactly. ``compile_s`` is the start-up
(spawning the processes or the cluster and importing avc there), timed apart; ``ratio_cold``
includes it.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

WORKERS = 2


def _spec(quick: bool) -> dict:
    mesh = [150.0, 300.0, 450.0, 600.0] if quick else [120.0, 180.0, 240.0, 300.0, 360.0, 420.0,
                                                       480.0, 540.0, 600.0, 700.0, 800.0, 900.0]
    return {"sweep": {"name": "bench"},
            "grid": {"concept": ["c3", "c4"], "mesh_hz": mesh},
            "fixed": {"rotor.element_refinement": 12 if quick else 16}}


def _serial_loop(cases):
    """A plain run_case loop (run in a spawned one-BLAS-thread process); returns (seconds, records)."""
    from avc.sweep import run_one

    t0 = time.perf_counter()
    recs = [run_one(c) for c in cases]
    return time.perf_counter() - t0, recs


def run(quick: bool = False) -> list:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:                 # the dask extra is not installed: its row is skipped, with a note
        Client = LocalCluster = None

    from avc.sweep import case_id, load_spec, local_pool, make_rows, run_sweep, start_pool

    spec = load_spec(_spec(quick))
    cases = spec.cases()
    n = len(cases)

    # serial baseline: one warm process, one BLAS thread
    pool1 = local_pool(1)
    start_pool(pool1, 1)
    t_serial, recs = pool1.submit(_serial_loop, cases).result()
    pool1.shutdown()
    ids = [case_id(c) for c in cases]
    serial_rows = make_rows(list(zip(ids, cases)), dict(zip(ids, recs)))
    serial_ok = all(r["status"] == "ok" for r in serial_rows)

    out = []
    with tempfile.TemporaryDirectory() as tmp:
        # local process pool: start-up timed apart, then the sweep on the warm pool
        t0 = time.perf_counter()
        pool = local_pool(WORKERS)
        t_start = start_pool(pool, WORKERS)
        res = run_sweep(spec, Path(tmp) / "local", executor=pool, progress=False)
        t_cold = time.perf_counter() - t0
        pool.shutdown()
        def row(label, res, t_start, t_cold):
            ratio = t_serial / res.wall_s
            return {
                "name": f"sweep, {n} frequency cases (refinement {spec.fixed['rotor.element_refinement']}), {label}",
                "samples_per_s": n / res.wall_s, "wall_s": res.wall_s, "workers": WORKERS,
                "baseline": "serial", "baseline_samples_per_s": n / t_serial, "ratio": ratio,
                "parallel_efficiency": ratio / WORKERS, "ratio_cold": t_serial / t_cold, "compile_s": t_start,
                "ok": bool(serial_ok and res.n_failed == 0 and res.rows == serial_rows)}

        out.append(row(f"local pool x{WORKERS}", res, t_start, t_cold))
        if LocalCluster is None:
            out.append({"name": f"sweep, {n} frequency cases, Dask LocalCluster {WORKERS}x1", "ok": None,
                        "skipped": "dask[distributed] is not installed (pip install -e '.[dask]')"})
            return out

        # Dask LocalCluster, 2 worker processes x 1 thread
        t0 = time.perf_counter()
        import logging

        logging.getLogger("distributed").setLevel(logging.CRITICAL)   # shutdown chatter, not results
        cluster = LocalCluster(n_workers=WORKERS, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.CRITICAL)
        with Client(cluster, set_as_default=False) as c:
            c.run(__import__, "avc.studies.cases")                       # import avc in every worker
        t_start = time.perf_counter() - t0
        try:
            res = run_sweep(spec, Path(tmp) / "dask", executor="dask", dask_address=cluster.scheduler_address,
                            progress=False)
        finally:
            cluster.close()
        out.append(row(f"Dask LocalCluster {WORKERS}x1", res, t_start, res.wall_s + t_start))
    return out


def _describe(r) -> str:
    if r.get("skipped"):
        return f"{r['name']}: skipped, {r['skipped']}"
    return (f"{r['name']}: {r['samples_per_s']:.3g} cases/s vs serial {r['baseline_samples_per_s']:.3g} "
            f"cases/s, ratio {r['ratio']:.2f}, parallel efficiency {100 * r['parallel_efficiency']:.0f} %, "
            f"start-up {r['compile_s']:.2f} s (ratio with start-up {r['ratio_cold']:.2f}), ok={r['ok']}")


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv, quick_help="8 cases at refinement 12")

if __name__ == "__main__":
    raise SystemExit(main())
