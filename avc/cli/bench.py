"""``avc bench``: run the benchmarks in benchmarks/ and print one table.

Each benchmark module ``benchmarks/bench_*.py`` has ``run(quick) -> list[dict]`` with keys
``name, samples_per_s, baseline, baseline_samples_per_s, ratio, compile_s, ok``; every one checks
its own answer, and ``avc bench`` exits 1 when any answer is wrong. A row that could not run (its
optional dependency, such as the dask extra, is not installed) carries ``skipped``, a note, instead of
a result: it is listed, and counts neither way. Each benchmark runs in its own
process (``python -m benchmarks.bench_X --json``), so avc never imports benchmarks (they import avc)
and every compile time is a cold one.
"""
from __future__ import annotations

import importlib.util
import json
import os
import platform
import subprocess
import sys
import time

from avc.errors import InputError

BENCHMARKS = ("bench_compare", "bench_closedloop", "bench_absorber", "bench_frequency", "bench_sweep", "bench_stability",
              "bench_plant_build", "bench_broadband", "bench_controllers")


def register(sub) -> None:
    p = sub.add_parser("bench", help="run the benchmark suite (samples/s, baselines, ratios, compile time)",
                       description="Runs every benchmark of benchmarks/ in one process: the closed loop "
                                   "(full and truncated plant, narrowband and FIR) against a numpy loop and "
                                   "control.forced_response, the absorber integrator against solve_ivp, the "
                                   "frequency sweep against python-control, the sweep's parallel efficiency. "
                                   "Rates are samples (or cases) per second; compile time is reported apart.")
    p.add_argument("--quick", action="store_true", help="shorter runs (for a smoke test)")
    p.add_argument("--only", default=None, help=f"comma-separated subset of {','.join(BENCHMARKS)}")
    p.add_argument("--json", action="store_true", help='print {"machine": ..., "results": [...]}')
    from avc.cli.progress import add_quiet_arg

    add_quiet_arg(p)
    p.set_defaults(func=cmd_bench)


def machine_info() -> dict:
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import numba
    import numpy
    import scipy

    return {"platform": platform.platform(), "cpu": cpu, "cores": os.cpu_count(),
            "python": platform.python_version(), "numpy": numpy.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__}


def cmd_bench(args) -> int:
    names = BENCHMARKS if args.only is None else tuple(n.strip() for n in args.only.split(",") if n.strip())
    for n in names:
        if n not in BENCHMARKS:
            raise InputError(f"--only: unknown benchmark {n!r}; allowed: {', '.join(BENCHMARKS)}")
    from avc.cli.progress import Progress

    results = []
    t_all = time.perf_counter()
    bar = Progress("avc bench", total=len(names), unit="benchmark", quiet=args.quiet)
    for n in names:
        spec = importlib.util.find_spec("benchmarks")          # locates the folder, imports nothing
        if spec is None or not spec.origin or not os.path.exists(os.path.join(os.path.dirname(spec.origin),
                                                                               f"{n}.py")):
            sys.stderr.write(f"avc bench: {n} is not available in this installation, skipped\n")
            continue
        if bar.active:
            bar(0, label=n)
        elif not (args.json or args.quiet):
            sys.stderr.write(f"avc bench: running {n} ...\n")
        for row in _run_benchmark(n, spec, args.quick):
            row = dict(row)
            row["benchmark"] = n
            results.append(row)
        bar(1)
    bar.close()
    from avc.io import to_jsonable

    out = {"machine": machine_info(), "quick": bool(args.quick), "wall_s": time.perf_counter() - t_all,
           "results": to_jsonable(results)}
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        m = out["machine"]
        print(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, numpy {m['numpy']}, numba {m['numba']}")
        print(f"{'benchmark':<58} {'samples/s':>11} {'baseline':>11} {'ratio':>8} {'compile s':>9}  ok  baseline")
        for r in out["results"]:
            if r.get("skipped"):
                print(f"{r['name'][:58]:<58} skipped: {r['skipped']}")
                continue
            sps = r.get("samples_per_s")
            bps = r.get("baseline_samples_per_s")
            ratio = r.get("ratio")
            comp = r.get("compile_s")
            print(f"{r['name'][:58]:<58} {_g(sps):>11} {_g(bps):>11} {_g(ratio, 'x'):>8} {_g(comp):>9}  "
                  f"{'yes' if r.get('ok') else 'NO '} {r.get('baseline', '')}")
        print(f"total {out['wall_s']:.1f} s")
    return 0 if all(r.get("ok") for r in results if not r.get("skipped")) else 1


def _run_benchmark(name: str, spec, quick: bool) -> list:
    """Rows of ``python -m benchmarks.<name> --json [--quick]``, run in a fresh interpreter with the folder
    that holds ``benchmarks`` first on its path; a benchmark that crashes is one row with ``ok: false``."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(spec.origin)))
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    cmd = [sys.executable, "-m", f"benchmarks.{name}", "--json"] + (["--quick"] if quick else [])
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, env=env, text=True)
    try:
        rows = json.loads(proc.stdout)
    except ValueError:
        rows = None
    if not isinstance(rows, list):
        return [{"name": f"{name} (crashed, exit status {proc.returncode})", "ok": False}]
    return rows


def _g(v, suffix=""):
    if v is None:
        return "-"
    return f"{v:.3g}{suffix}"
