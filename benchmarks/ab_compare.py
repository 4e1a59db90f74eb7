"""A/B of the main job: ``avc compare`` as a user runs it (a fresh command, numba's cache warm), this
checkout against another one, in turns, on the same machine under the same load.

    git worktree add --detach /tmp/base REV
    python benchmarks/ab_compare.py --baseline /tmp/base [--rounds 7] [--json]

Each round runs both checkouts once, in alternating order (A B, then B A, ...), so a machine that
speeds up or slows down during the run weighs on both alike. One warm-up run of each comes first (it
compiles or loads the numba cache, and is not counted). Both use this interpreter, with PYTHONPATH
naming the checkout, so the same packages serve both, and with bytecode caching on whatever the
environment says (a user's install writes .pyc; without them each run compiles its sources anew).
Reported: every round's wall time, the medians, and their ratio (this / baseline). The answer is checked: the active concepts' rows of both runs'
summary.json hold the same numbers (within 1e-9 relative; their words and the absorber's rows may
change between versions), or the row says ok=False.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def _run(checkout: Path, out: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(checkout))
    env.pop("PYTHONDONTWRITEBYTECODE", None)   # as a user runs it: the warm-up writes both trees' .pyc
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "avc", "compare", "--out", str(out)], cwd=out.parent, env=env,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _numbers(rows) -> list:
    """The active concepts' rows, their numeric fields only."""
    return [{k: v for k, v in r.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
            for r in rows if r["concept"] != "absorber"]


def _same(a, b, rel=1e-9) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return all(_same(a[k], b[k], rel) for k in a.keys() & b.keys())
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y, rel) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=rel, abs_tol=1e-300)
    return a == b


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--baseline", required=True, type=Path, help="the other checkout (a git worktree)")
    ap.add_argument("--rounds", type=int, default=7, help="rounds of one run each (default 7)")
    ap.add_argument("--json", action="store_true", help="print the row as JSON")
    a = ap.parse_args(argv)
    sides = {"this": HERE, "baseline": a.baseline.resolve()}
    times = {k: [] for k in sides}
    with tempfile.TemporaryDirectory() as d:
        outs = {k: Path(d) / k / "report" for k in sides}
        for k, checkout in sides.items():
            outs[k].parent.mkdir()
            _run(checkout, outs[k])                       # warm-up: the numba cache, not counted
        for i in range(a.rounds):
            order = list(sides) if i % 2 == 0 else list(reversed(list(sides)))
            for k in order:
                times[k].append(_run(sides[k], outs[k]))
        rows = {k: _numbers(json.loads((outs[k] / "summary.json").read_text())["rows"]) for k in sides}
    med = {k: statistics.median(v) for k, v in times.items()}
    row = {"name": "avc compare, fresh command, warm", "this_s": times["this"], "baseline_s": times["baseline"],
           "this_median_s": med["this"], "baseline_median_s": med["baseline"],
           "ratio": med["this"] / med["baseline"], "baseline": str(sides["baseline"]),
           "ok": len(rows["this"]) == len(rows["baseline"]) > 0 and _same(rows["this"], rows["baseline"])}
    if a.json:
        print(json.dumps(row, indent=2))
    else:
        print(f"{row['name']}: this {med['this']:.2f} s, baseline {med['baseline']:.2f} s (medians of "
              f"{a.rounds}), ratio {row['ratio']:.2f}; same active rows: {row['ok']}\n"
              f"    this     {', '.join(f'{t:.2f}' for t in times['this'])}\n"
              f"    baseline {', '.join(f'{t:.2f}' for t in times['baseline'])}")
    return 0 if row["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
