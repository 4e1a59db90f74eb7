"""Benchmark: the controller benchmarks' quick matrix (avc.controller_benchmark, in one process), its cost
in samples per second and cells per minute, beside the same cells run one by one through ``avc fxlms
--json``, each its own process as a user would run them (``--quick``: the first 4 of them). The answer
check: each of those runs gives the cell's attenuation and divergence (the gain-error, run-up, mesh-step
and drift cells need other flags and are left out of the comparison). A matrix cell costs more than the bare run: it
also computes the exact loop's eigenvalues and the envelope fit.

    python benchmarks/bench_controllers.py [--json] [--quick]
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time


def _fxlms_args(cell, variant, condition, settings):
    """``avc fxlms`` flags that repeat one cell (None: a condition the command cannot express)."""
    if (condition["gain_error"] != 0.0 or condition["runup_ratio"] is not None or not cell["applies"]
            or condition.get("mesh_step_ratio") is not None or condition.get("drift_parameter") is not None):
        return None
    args = ["fxlms", "--concept", variant["concept"] or settings["concept"], "--mesh-hz", f"{settings['mesh_hz']!r}",
            "--duration-s", f"{settings['duration_s']!r}", "--seed", str(settings["seed"]), "--form", variant["form"],
            "--mu", repr(cell["mu"]), "--no-stability-check", "--leak", repr(cell["leak"]),
            "--model", variant["model"], "--model-phase-error-deg", repr(condition["phase_error_deg"]),
            "--snr-ref-db", repr(condition["snr_ref_db"]), "--snr-err-db", repr(condition["snr_err_db"]),
            "--harmonics", str(variant["harmonics"]), "--json"]
    if variant["form"] == "fir":
        args += ["--taps", str(variant["taps"])]
    if variant["normalized"]:
        args.append("--normalized")
    if variant.get("update") == "modified":
        args.append("--modified")
    return args


def _cli(args):
    """``python -m avc ARGS`` in a process of its own (benchmarks never import the command line)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-m", "avc", *args], capture_output=True, text=True, env=env, timeout=600)
    return r.returncode, r.stdout


def run(quick: bool = False) -> list:
    import avc

    scn = avc.load_scenario()
    t0 = time.perf_counter()
    avc.controller_benchmark(scn, ["fxlms-nb"], ["nominal"], quick=True, edges=False)   # compile, caches
    compile_s = time.perf_counter() - t0
    duration = 0.5 if quick else 1.0
    bench = avc.controller_benchmark(scn, quick=True, duration_s=duration)
    t = bench.timing
    n_runs = t["cells_run"] + sum(e.runs for e in bench.edges)
    samples = t["samples_per_cell"] * n_runs
    variants = {v["name"]: v for v in bench.variants}
    conditions = {c["name"]: c for c in bench.conditions}
    ok, n_cli, t_cli, worst = True, 0, 0.0, 0.0
    for c in bench.cells:
        cell = json.loads(json.dumps(c.__dict__))
        args = _fxlms_args(cell, variants[c.variant], conditions[c.condition], bench.settings)
        if args is None or (quick and n_cli >= 4):
            continue
        t1 = time.perf_counter()
        rc, text = _cli(args)
        t_cli += time.perf_counter() - t1
        n_cli += 1
        js = json.loads(text) if rc == 0 else {}
        if rc != 0 or bool(js["diverged"]) != c.diverged:
            ok = False
            continue
        if c.attenuation_db is not None:
            dev = abs(js["attenuation_db"][0] - c.attenuation_db) / max(abs(c.attenuation_db), 1e-12)
            worst = max(worst, dev)
            ok = ok and dev < 1e-9
    rate = samples / t["wall_s"]
    base = t["samples_per_cell"] * n_cli / t_cli if t_cli > 0 else math.nan
    return [{"name": f"controllers --quick matrix, {len(bench.cells)} cells + {n_runs - t['cells_run']} edge runs "
                     f"of {duration:g} s, one process",
             "samples_per_s": rate, "baseline": f"{n_cli} of the cells one by one through avc fxlms --json (a process each)",
             "baseline_samples_per_s": base, "ratio": rate / base if base == base else None, "compile_s": compile_s,
             "cells_per_min": 60.0 * len(bench.cells) / t["wall_s"],
             "baseline_cells_per_min": 60.0 * n_cli / t_cli if t_cli > 0 else None,
             "max_rel_attenuation_difference": worst, "ok": bool(ok and n_cli > 0)}]


def _describe(r) -> str:
    return (f"{r['name']}: {r['samples_per_s']:.3g} samples/s, {r['cells_per_min']:.0f} cells/min vs "
            f"{r['baseline']}: {r['baseline_samples_per_s']:.3g} samples/s, {r['baseline_cells_per_min']:.0f} "
            f"cells/min, ratio {r['ratio']:.2f}; compile {r['compile_s']:.1f} s; attenuation equal to "
            f"{r['max_rel_attenuation_difference']:.1e} (rel); {'ok' if r['ok'] else 'WRONG'}")


def main(argv=None) -> int:
    from benchmarks._common import bench_main

    return bench_main(run, _describe, __doc__, argv, quick_help="0.5 s cells instead of 1 s")


if __name__ == "__main__":
    raise SystemExit(main())
