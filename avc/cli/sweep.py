"""``avc sweep SPEC.toml``: run the Cartesian grid of cases of a spec, locally or on Dask, resumable."""
from __future__ import annotations

import json
import sys

from avc.cli.common import add_allow_large_arg, work_limit_in_flags
from avc.cli.progress import bar_enabled
from avc.errors import InputError

_SHOW_ROWS = 10
# result columns the summary table shows when the rows have them (the rest are in results.csv)
RESULT_COLS = ("attenuation_db", "si_db", "residual_db", "force_n", "power_va", "voltage_v", "converged_s",
               "within_limits")


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="run a grid of cases (TOML spec) on all cores or a Dask cluster; resumable",
        description="Run every case of the [grid] of SPEC.toml (Cartesian product, last key fastest; "
                    "[fixed] values added to each case) with avc.studies.cases.run_case. Frequencies in Hz, "
                    "scenario keys in SI units (e.g. rotor.shaft_radius_m in m). Each finished case is "
                    "appended to OUT/cases.jsonl; at the end OUT/results.csv and OUT/results.parquet "
                    "(results.json without pyarrow) hold one row per case in grid order. A failing case "
                    "is recorded with its reason and the sweep goes on. Every grid and fixed value is checked "
                    "(concept names, ranges, inf only where allowed) before any case runs. Exit status: 0 "
                    "when every case ran, 1 when any case failed (\"N of M cases failed\" on stderr), 2 "
                    "for a bad spec or option, 130 after Ctrl-C (SIGINT) and 143 after SIGTERM: the "
                    "workers are stopped at once and --resume runs the cases left. Example spec: "
                    "avc/scenarios/sweep_example.toml.")
    p.add_argument("spec", metavar="SPEC.toml", help="sweep spec: [sweep] name/kind/scenario, [grid], [fixed]")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: sweep-<name>/ in the current folder); must be new or "
                        "empty unless --resume")
    p.add_argument("--workers", metavar="N", type=int, default=None,
                   help="local worker processes, one BLAS thread each (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run on an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 "
                        "(needs pip install avc[dask]); same rows as the local run")
    p.add_argument("--resume", action="store_true",
                   help="keep the cases already in OUT/cases.jsonl and run only the others")
    p.add_argument("--json", action="store_true",
                   help='print JSON {"n_cases", "n_failed", "out", "wall_s", "files", "rows"} (no progress bar)')
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_allow_large_arg(p)
    p.set_defaults(func=cmd_sweep)


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v)


def _table(rows, cols) -> str:
    cells = [[c for c in cols]] + [[_fmt(r.get(c)) for c in cols] for r in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cols))]
    lines = ["  ".join(s.ljust(w) for s, w in zip(row, widths)).rstrip() for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _failed_status(res) -> int:
    """1 (with "N of M cases failed" on stderr) if any case failed, else 0."""
    if res.n_failed:
        sys.stdout.flush()
        sys.stderr.write(f"avc sweep: {res.n_failed} of {res.n_cases} cases failed (status and error columns of "
                         f"{res.out_dir}/results.csv)\n")
        return 1
    return 0


def cmd_sweep(args) -> int:
    from avc.sweep import SweepInterrupted

    try:
        return _cmd_sweep(args)
    except SweepInterrupted as stop:
        name = "SIGINT" if stop.signum == 2 else "SIGTERM" if stop.signum == 15 else f"signal {stop.signum}"
        sys.stderr.write(f"avc sweep: stopped by {name}; {stop.n_done} of {stop.n_cases} cases are in "
                         f"{stop.journal}; run the same command with --resume to finish\n")
        return 128 + stop.signum


def _cmd_sweep(args) -> int:
    import contextlib
    from pathlib import Path

    from avc.io import out_lock, to_jsonable
    from avc.sweep import default_workers, encode_inf, load_spec, run_sweep

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers: expected a whole number >= 1, got {args.workers}")
    spec = load_spec(args.spec)
    out = Path(args.out) if args.out else Path(f"sweep-{spec.name}")
    # a given --out is locked by main for the whole command; the default folder is locked here
    with contextlib.nullcontext() if args.out else out_lock(out), work_limit_in_flags({"grid": "[grid]"}):
        res = run_sweep(spec, out, executor="dask" if args.dask else "local", workers=args.workers,
                        dask_address=args.dask, resume=args.resume, progress=bar_enabled(args.quiet or args.json),
                        allow_large=args.allow_large)
    if args.json:
        print(json.dumps(to_jsonable(encode_inf({"n_cases": res.n_cases, "n_failed": res.n_failed,
                                                 "out": str(out), "wall_s": res.wall_s,
                                                 "n_resumed": res.n_resumed, "files": res.files,
                                                 "rows": res.rows})), allow_nan=False))
        return _failed_status(res)
    n_local = min(args.workers or default_workers(), max(res.n_cases - res.n_resumed, 1))
    where = f"Dask {args.dask}" if args.dask else f"{n_local} local worker process(es)"
    summary = [
        ("sweep", f"{spec.name} (kind {spec.kind}, {where})"),
        ("cases", f"{res.n_cases} ({res.n_cases - res.n_resumed} run now, {res.n_resumed} from the journal)"),
        ("failed", f"{res.n_failed}" + (" (see the status and error columns)" if res.n_failed else "")),
        ("wall time", f"{res.wall_s:.2f} s"),
        ("files", ", ".join(res.files)),
    ]
    print("\n".join(f"{k:<10} {v}" for k, v in summary))
    failed = [r for r in res.rows if r["status"] != "ok"]
    for r in failed[:5]:
        print(f"failed    {r['id']}: {r.get('error')}")
    if len(failed) > 5:
        print(f"failed    ... and {len(failed) - 5} more")
    if spec.fixed:
        print(f"{'fixed':<10} " + ", ".join(f"{k} = {_fmt(v)}" for k, v in spec.fixed.items()))
    case_cols = list(spec.grid)
    metric_cols = [c for c in RESULT_COLS if any(r.get(c) is not None for r in res.rows)]
    cols = ["id", "status", *case_cols, *metric_cols]
    n = min(_SHOW_ROWS, len(res.rows))
    print(f"\nfirst {n} of {len(res.rows)} rows (all columns in {out / 'results.csv'}):")
    print(_table(res.rows[:n], cols))
    sys.stdout.flush()
    return _failed_status(res)
