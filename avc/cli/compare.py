"""``avc compare``: the main job (see avc.studies.compare)."""
from __future__ import annotations

import json
import time

from avc.cli.common import add_scenario_args
from avc.cli.progress import add_quiet_arg


def register(sub) -> None:
    p = sub.add_parser("compare", help="compare the four actuator concepts and the absorber (the main job)",
                       description="Runs the FxLMS loop for each active concept (1 torque, 1 force, 2, 3, 4) at "
                                   "each mesh frequency, the absorber model at the same frequencies and the "
                                   "frequency-domain study of the band; prints a table and the verdicts and writes "
                                   "a report folder. Levels in dB re 1 m/s^2 (peak, at the mesh line); force in N "
                                   "(torque as T/R_g); voltage V, current mA, apparent power VA.")
    add_scenario_args(p)
    p.add_argument("--mesh-hz", default="150,300,500,800",
                   help="comma-separated mesh frequencies [Hz] (default 150,300,500,800)")
    p.add_argument("--duration-s", type=float, default=2.0, help="simulated time per FxLMS run [s] (default 2)")
    p.add_argument("--absorber-target", default="torsion", choices=("torsion", "mesh"),
                   help="the rotor mode the absorber is tuned to: torsion (the gear-pair torsion mode, ~190 Hz "
                        "with its mass) or mesh (the mesh mode, ~6.9 kHz). A mesh frequency on that mode joins "
                        "--mesh-hz, so the table shows the absorber where it can work beside the forced lines "
                        "where it cannot (default torsion)")
    p.add_argument("--snr-err-db", type=float, default=40.0,
                   help="error-sensor SNR [dB] re the uncontrolled housing level (default 40; inf = no noise)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    p.add_argument("--form", default="narrowband", choices=("narrowband", "fir"),
                   help="controller form (default narrowband)")
    p.add_argument("--out", metavar="DIR", default="avc-report",
                   help="report folder (default avc-report/): summary.json, summary.csv, report.md, PNGs, "
                        "scenario.toml")
    p.add_argument("--json", action="store_true", help="print summary.json instead of the table")
    p.add_argument("--goal", metavar="GOALS",
                   help="comma-separated control goals (point, points, mesh_force, kinetic_energy, or all): "
                        "instead of the concept runs, each goal's frequency-domain optimum and its FxLMS run "
                        "(--duration-s) per concept at each "
                        "--mesh-hz, with the point and the rigid housing, and whether the rigid housing "
                        "changes the concepts' ranking (docs/housing.rst); writes no report folder")
    p.add_argument("--goal-sensors", default="housing,housing.dvn_out,housing.foot1",
                   help="with --goal: the sensors of the point goal (the first) and the points goal "
                        "(default %(default)s)")
    add_quiet_arg(p)
    p.set_defaults(func=cmd_compare)


def cmd_compare(args) -> int:
    from avc.cli.common import parse_hz_list
    from avc.report.compare import compare_report, summary_json, table_lines
    from avc.studies.compare import check_settings, compare_mesh_hz
    from avc.scenario import load_scenario

    scn = load_scenario(args.scenario, args.overrides)
    mesh = parse_hz_list(args.mesh_hz)
    if args.goal is not None:
        return _goal_compare(scn, args, mesh)
    check_settings(mesh, args.duration_s, args.snr_err_db)
    n_pts = len(compare_mesh_hz(scn, mesh, args.absorber_target)[0])
    n_units = 1 + 5 * n_pts + 2 * n_pts + 2 * n_pts   # band, concepts, pairs, absorber
    from avc.cli.progress import Progress

    t0 = time.perf_counter()
    with Progress("avc compare", total=n_units, unit="run", quiet=args.quiet) as bar:
        def tick(label):
            bar(1, label=label)

        cmp, files, command = compare_report(scn, args.out, progress=tick, mesh_hz=mesh, duration_s=args.duration_s,
                                             snr_err_db=args.snr_err_db, seed=args.seed, form=args.form,
                                             absorber_target=args.absorber_target)
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps(summary_json(cmp), allow_nan=False))
        return 0
    s = cmp.settings
    print(f"avc compare: scenario {s['scenario']}, FxLMS {s['form']} (exact model), fs {s['fs_hz']:g} Hz, "
          f"delay {s['delay_samples']} sample, sensor SNR {s['snr_err_db']:g} dB, {s['duration_s']:g} s per run")
    print(f"absorber tuned to the {cmp.absorber['target_label']} ({s['absorber_target_f_hz']:.1f} Hz); the "
          f"{s['absorber_point_hz']:.1f} Hz rows sit on that mode; floor+ = line residual - predicted noise floor [dB]")
    print("levels: housing acceleration at the mesh line, dB re 1 m/s^2; force in N (torque as T/R_g)")
    print()
    for line in table_lines(cmp):
        print(line)
    print()
    print("verdicts:")
    for v in cmp.verdicts:
        print(f"  - {v}")
    print()
    print(f"report: {args.out}/ ({', '.join(files)}), {wall:.1f} s")
    print(f"repeat: {command}")
    return 0


def _goal_compare(scn, args, mesh) -> int:
    """``avc compare --goal``: the goals' frequency-domain optima side by side (avc.studies.goals)."""
    from avc.studies.goals import CANCELLED_DB, GOALS, goal_compare

    goals = GOALS if args.goal.strip() == "all" else tuple(g.strip() for g in args.goal.split(","))
    sensors = tuple(s.strip() for s in args.goal_sensors.split(","))
    cmp = goal_compare(scn, goals, mesh, sensors, fxlms_duration_s=args.duration_s)
    if args.json:
        print(json.dumps(cmp.to_dict(), allow_nan=False))
        return 0

    def db(x):
        return "cancel" if x >= CANCELLED_DB else f"{x:6.1f}"

    print(f"avc compare --goal: scenario {scn.name}, frequency-domain optimum u = -pinv(G) d at each mesh line, "
          f"TE {scn.time.te_harmonics_m[0]:g} m, variant {scn.study.variant}; sensors {', '.join(sensors)}")
    print("force in N (torque as T/R_g), stack power VA (c3, c4); reductions in dB of the goal and of each "
          "goal meanwhile (negative: louder); beside them the narrowband FxLMS run on the goal's loop plant "
          f"({args.duration_s:g} s, its last 20 %): its force and the goal's reduction (* not converged; "
          "mesh_force has no loop plant)")
    head = f"{'housing':7s} {'goal':14s} {'concept':9s} {'mesh Hz':>7s} {'force N':>9s} {'power VA':>9s} " + \
        " ".join(f"{g[:10]:>10s}" for g in GOALS) + f" {'FxLMS N':>9s} {'FxLMS dB':>9s}"
    print(head)
    for r in cmp.rows:
        pw = "" if r["power_va"] is None else f"{r['power_va']:.3g}"
        fx = ("" if r["fxlms_force_n"] is None else f"{r['fxlms_force_n']:.4g}" + ("" if r["fxlms_converged"] else "*"))
        fx_db = "" if r["fxlms_reduction_db"] is None else db(r["fxlms_reduction_db"]).strip()
        print(f"{r['housing']:7s} {r['goal']:14s} {r['concept']:9s} {r['mesh_hz']:7g} {r['force_n']:9.4g} {pw:>9s} "
              + " ".join(f"{db(r['others_db'][g]):>10s}" for g in GOALS) + f" {fx:>9s} {fx_db:>9s}")
    print()
    print("verdicts:")
    for v in cmp.verdicts:
        print(f"  - {v}")
    return 0
