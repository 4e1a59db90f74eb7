"""The command line every benchmark module shares: ``python benchmarks/bench_X.py [--json] [--quick]``."""
from __future__ import annotations

import argparse
import json
import os
import sys


def best_time(fn, repeat=3):
    """(the shortest wall time of ``repeat`` calls of ``fn`` [s], its last result)."""
    import math
    import time

    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def bench_main(run, describe, doc: str, argv=None, quick_help: str = "shorter runs (a smoke test)") -> int:
    """Parse --json/--quick, call ``run(quick)``, print the rows as JSON or ``describe(row)`` each;
    exit status 1 when any benchmark's answer check failed (a row with ``skipped``, e.g. one whose
    optional dependency is not installed, checked nothing)."""
    ap = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the result rows as JSON")
    ap.add_argument("--quick", action="store_true", help=quick_help)
    a = ap.parse_args(argv)
    rows = run(quick=a.quick)
    try:
        if a.json:
            print(json.dumps(rows, indent=2))
        else:
            for r in rows:
                print(describe(r))
        sys.stdout.flush()
    except BrokenPipeError:          # the reader went away (``... | head``): no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0 if all(r["ok"] for r in rows if not r.get("skipped")) else 1
