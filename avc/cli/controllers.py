"""``avc controllers``: the controller benchmarks (see avc.studies.controllers)."""
from __future__ import annotations

import json
import os
import time

from avc.cli.common import add_scenario_args
from avc.cli.progress import add_quiet_arg


def register(sub) -> None:
    from avc.studies.controllers import DEFAULT_CONDITIONS, DEFAULT_VARIANTS, QUICK_CONDITIONS, QUICK_VARIANTS

    p = sub.add_parser("controllers", help="benchmark the FxLMS variants under each condition, beside their theory",
                       description="Runs each FxLMS variant (narrowband, normalised, leaky, several lines, FIR, "
                                   "identified models, multichannel) under each condition (model phase and "
                                   "magnitude error, run-up, reference and sensor SNR, a mesh-frequency step, a "
                                   "drifting bearing stiffness) on the rotor; reports "
                                   "convergence time, the fitted time constant beside the mean-weight recursion's "
                                   "prediction, attenuation, misadjustment, force and stack power, whether it "
                                   "diverged, and the phase error at which each narrowband loop stops converging "
                                   "(bisection). Times in s, levels in dB, force in N, power in VA.")
    add_scenario_args(p)
    p.add_argument("--quick", action="store_true",
                   help=f"a small matrix ({', '.join(QUICK_VARIANTS)} x {', '.join(QUICK_CONDITIONS)}), 0.5 s "
                        "per cell, a 2.5 deg edge tolerance: well under a minute")
    p.add_argument("--variants", metavar="LIST", default=None,
                   help=f"comma-separated variants, from: {', '.join(DEFAULT_VARIANTS)} (all of them; the quick "
                        "set with --quick)")
    p.add_argument("--conditions", metavar="LIST", default=None,
                   help=f"comma-separated conditions, from: {', '.join(DEFAULT_CONDITIONS)} (all of them; the "
                        "quick set with --quick); nominal always runs first")
    p.add_argument("--concept", default="c4", help="the actuator of the variants that name none (default c4)")
    p.add_argument("--mesh-hz", type=float, default=300.0, help="mesh frequency [Hz] (default 300)")
    p.add_argument("--duration-s", type=float, default=None,
                   help="simulated time per cell [s] (2, or 0.5 with --quick)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random signal (default 0)")
    p.add_argument("--no-edges", action="store_true", help="skip the bisection of the phase-error edge")
    p.add_argument("--workers", metavar="N", type=int, default=None,
                   help="run the cells on N local processes (in this process without it)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="report folder: report.md, controllers.json (the cells), timing.json (the cost), heat "
                        "maps and convergence curves, and cells.jsonl, the journal --resume reads")
    p.add_argument("--resume", action="store_true", help="take the cells already in DIR/cells.jsonl from it")
    p.add_argument("--json", action="store_true", help="print the cells' JSON instead of the table")
    add_quiet_arg(p)
    p.set_defaults(func=cmd_controllers)


JOURNAL = "cells.jsonl"


def _names(text):
    return None if text is None else [x.strip() for x in text.split(",") if x.strip()]


def cmd_controllers(args) -> int:
    from avc.cli.progress import Progress
    from avc.errors import InputError
    from avc.report.controllers import change_lines, measure_table, verdicts, write_report
    from avc.scenario import load_scenario
    from avc.studies.controllers import controller_benchmark, matrix_size

    scn = load_scenario(args.scenario, args.overrides)
    journal = None
    if args.out is not None:
        out = os.path.expanduser(str(args.out))
        journal = os.path.join(out, JOURNAL)
        if os.path.exists(journal) and os.path.getsize(journal) and not args.resume:
            raise InputError(f"out_dir: {out} holds a benchmark journal; pass --resume or give another folder",
                             parameter="out_dir")
        if args.resume and not os.path.exists(journal):
            raise InputError(f"resume: {journal} does not exist", parameter="resume")
        os.makedirs(out, exist_ok=True)
    elif args.resume:
        raise InputError("resume: give the folder to resume with --out", parameter="resume")
    variants, conditions = _names(args.variants), _names(args.conditions)
    kw = dict(quick=args.quick, concept=args.concept, mesh_hz=args.mesh_hz, duration_s=args.duration_s,
              seed=args.seed, edges=not args.no_edges, journal=journal, resume=args.resume, workers=args.workers)
    t0 = time.perf_counter()
    with Progress("avc controllers", total=matrix_size(variants, conditions, args.quick, not args.no_edges), unit="run",
                  quiet=args.quiet) as bar:
        bench = controller_benchmark(scn, variants, conditions, progress=bar, **kw)
    files = write_report(bench, args.out) if args.out is not None else []
    wall = time.perf_counter() - t0
    if args.json:
        print(bench.to_json())
        return 0
    s = bench.settings
    print(f"avc controllers: concept {s['concept']}, {s['mesh_hz']:g} Hz, {s['duration_s']:g} s per cell, "
          f"{len(bench.cells)} cells, {bench.timing['cells_run']} run, {bench.timing['cells_resumed']} from the journal")
    for m, title in (("attenuation_db", "steady attenuation [dB]"), ("tau_fit_s", "fitted time constant [s]")):
        print()
        print(title)
        for line in measure_table(bench, m):
            if not line.startswith("|---"):
                print("  " + line.strip("|").replace(" | ", "  ").strip())
    changes = change_lines(bench)
    if changes:
        print()
        print("after a change during the run: the re-convergence beside the narrowband theory")
        for line in changes:
            if not line.startswith("|---"):
                print("  " + line.strip("|").replace(" | ", "  ").strip())
    print()
    print("verdicts:")
    for v in verdicts(bench):
        print(f"  - {v}")
    if files:
        print()
        print(f"report: {args.out}/ ({', '.join(files)})")
    print(f"{wall:.1f} s")
    return 0
