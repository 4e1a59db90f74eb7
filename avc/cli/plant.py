"""``avc modes``, ``avc concepts``, ``avc parametric``: the plant and the frequency-domain study."""
from __future__ import annotations

import csv
import io
import json

import numpy as np

from avc.cli.common import add_allow_large_arg, add_scenario_args, work_limit_in_flags
from avc.errors import InputError
from avc.io import atomic_dir, atomic_write_json, atomic_write_text, to_jsonable
from avc.scenario import key_table, load_scenario
from plant.rotor import CONCEPTS, CONCEPT_TITLES, VARIANTS


def register(sub) -> None:
    p = sub.add_parser("modes", help="modal table of the geared rotor (natural frequencies in Hz, labels)",
                       description="Natural frequencies (Hz) and a label per mode of the 75-DOF rotor "
                                   "(76 with --concept2).")
    add_scenario_args(p)
    p.add_argument("--concept2", action="store_true", help="the 76-DOF model of concept 2 (gear body on k_t)")
    p.add_argument("--max-hz", type=float, default=None, help="list only modes up to this frequency [Hz]")
    p.add_argument("--json", action="store_true", help="print JSON {n_dof, modes: [{f_hz, label}]}")
    p.add_argument("--list-keys", action="store_true", help="list every scenario key with its value, unit and allowed range (JSON with --json)")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("concepts", help="required force, piezo drive and SI of the four concepts over a band",
                       description="Frequency-domain comparison of the actuator concepts (Guan et al. 2004, "
                                   "Eqs. 11-22): required force to cancel the housing response to the TE, "
                                   "piezo voltage/current/power for concepts 3 and 4, sensitivity index, "
                                   "3/4 cross-point.")
    add_scenario_args(p)
    p.add_argument("--f-min-hz", type=float, default=None, help="band start [Hz] (default 100)")
    p.add_argument("--f-max-hz", type=float, default=None, help="band end [Hz] (default 1000)")
    p.add_argument("--points", type=int, default=None, help="number of frequency points (default 901)")
    add_allow_large_arg(p)
    p.add_argument("--variant", default=None, help="single (paper, default) or reaction (force pair on housing)")
    p.add_argument("--concepts", default=",".join(CONCEPTS),
                   help=f"comma-separated subset of {','.join(CONCEPTS)} (default: all of them)")
    p.add_argument("--combine", default=None, metavar="CONCEPTS",
                   help="two or three of c1_torque, c1_force, c3, c4 acting together, e.g. c3+c4: the "
                        "least-effort cancelling forces with each stack's voltage, current and power "
                        "(replaces the per-concept table; --out writes combine.json, combine.csv, combine.png)")
    p.add_argument("--effort", default=None, metavar="force|power",
                   help="with --combine: minimise the sum of |F_j|^2 (force, default) or of the stacks' "
                        "apparent power per N^2 times |F_j|^2 (power)")
    p.add_argument("--out", metavar="DIR", default=None, help="write concepts.json, concepts.csv and the plots")
    p.add_argument("--json", action="store_true", help="print the JSON result")
    p.set_defaults(func=cmd_concepts)

    p = sub.add_parser("parametric", help="cross-point against shaft diameter and bearing stiffness (Fig. 14)",
                       description="Shaft diameter 6.35 / 9.52 / 12.7 mm and bearing stiffness x0.5 / x2.")
    add_scenario_args(p)
    p.add_argument("--variant", default=None, help="single (default) or reaction")
    p.add_argument("--out", metavar="DIR", default=None, help="write parametric.json and fig14_parametric.png")
    p.add_argument("--json", action="store_true", help="print the JSON result")
    add_allow_large_arg(p)
    p.set_defaults(func=cmd_parametric)


def _scenario(args):
    return load_scenario(args.scenario, args.overrides)


def _check_variant(v):
    if v is not None and v not in VARIANTS:
        raise InputError(f"--variant: unknown variant {v!r}; allowed: {', '.join(VARIANTS)}")


def cmd_modes(args) -> int:
    from avc.studies.frequency import RotorFRF
    from plant.rotor import mode_labels

    scn = _scenario(args)
    if args.list_keys:
        rows = key_table(scn)
        if args.json:
            print(json.dumps({"scenario": scn.name, "keys": rows}, allow_nan=False))
            return 0
        for r in rows:
            value = tuple(r["value"]) if isinstance(r["value"], list) else r["value"]
            print(f"{r['key']} = {value!r}  [{r['unit']}, {r['range']}]")
        return 0
    pl = RotorFRF.build(scn.rotor, concept2=args.concept2)
    labels = mode_labels(pl.model, pl.modes)
    f = pl.modes.f_hz
    keep = np.ones(len(f), bool) if args.max_hz is None else f <= args.max_hz
    modes = [{"f_hz": float(fi), "label": lab} for fi, lab, k in zip(f, labels, keep) if k]
    if args.json:
        print(json.dumps({"n_dof": pl.model.n_dof, "scenario": scn.name, "modes": modes}))
        return 0
    print(f"geared rotor, {pl.model.n_dof} DOF ({scn.name}); modal damping {scn.rotor.modal_damping:g}")
    print(f"{'mode':>4}  {'f [Hz]':>10}  label")
    for i, m in enumerate(modes, 1):
        print(f"{i:>4}  {m['f_hz']:>10.2f}  {m['label']}")
    return 0


def _concepts_csv(js) -> str:
    buf = io.StringIO()
    wr = csv.writer(buf)
    cols = [("f_hz", js["f_hz"]), ("housing_accel_te_db", js["housing_accel_te_db"]),
            ("mesh_force_n", js["mesh_force_n"])]
    for c, d in js["concepts"].items():
        cols.append((f"{c}_force_n", d["force_n"]))
        for k in ("voltage_v", "current_a", "power_va"):
            if k in d:
                cols.append((f"{c}_{k}", d[k]))
    si = {("si_c2_db" if c == "c2" else "si_c1_c3_c4_db"): v for c, v in js["si_db"].items()}
    cols.extend(sorted(si.items()))
    wr.writerow([n for n, _ in cols])
    for row in zip(*[v for _, v in cols]):
        wr.writerow([f"{x:.9g}" for x in row])
    return buf.getvalue()


def cmd_concepts(args) -> int:
    from avc.studies.frequency import band_summary, concept_study, housing_level_origin

    _check_variant(args.variant)
    if args.combine is not None or args.effort is not None:
        return cmd_combine(args)
    scn = _scenario(args)
    concepts = tuple(c.strip() for c in args.concepts.split(",") if c.strip())
    for c in concepts:
        if c not in CONCEPTS:
            raise InputError(f"--concepts: unknown concept {c!r}; allowed: {', '.join(CONCEPTS)}")
    if not concepts:
        raise InputError(f"--concepts: give at least one of {', '.join(CONCEPTS)}")
    with work_limit_in_flags({"points": "--points"}):
        study = concept_study(scn, args.f_min_hz, args.f_max_hz, args.points, args.variant, concepts,
                              allow_large=args.allow_large)
    js = study.to_dict()
    js["scenario"] = scn.name
    js["summary"] = band_summary(study)
    js["housing_level"] = to_jsonable(housing_level_origin(scn, study))
    if args.out:
        from avc.report.plots import study_plots

        with atomic_dir(args.out) as out:        # the whole set appears at once, or none of it
            study_plots(study, out, piezo=scn.piezo)
            atomic_write_text(out / "concepts.csv", _concepts_csv(js))
            atomic_write_json(out / "concepts.json", js)
    if args.json:
        print(json.dumps(js, allow_nan=False))
        return 0
    _print_concepts(study, js, scn)
    if args.out:
        print(f"\nwrote {args.out}/concepts.json, concepts.csv and fig08-fig13 PNGs")
    return 0


def _print_concepts(study, js, scn):
    f = study.f_hz
    print(f"required actuation to cancel the housing response to {study.te_m * 1e6:g} um TE "
          f"({study.variant}-coordinate variant, scenario {scn.name})")
    marks = np.unique(np.clip(np.searchsorted(f, np.linspace(f[0], f[-1], 10)), 0, len(f) - 1))
    hdr = f"{'f [Hz]':>8} {'a_TE [dB]':>9} " + " ".join(f"{c + ' [N]':>13}" for c in study.force)
    hdr += f" {'V3 [V]':>8} {'V4 [V]':>8} {'W3 [VA]':>9} {'W4 [VA]':>9}"
    print(hdr)
    for i in marks:
        row = f"{f[i]:>8.1f} {js['housing_accel_te_db'][i]:>9.1f} "
        row += " ".join(f"{study.force_n(c)[i]:>13.4g}" for c in study.force)
        for c in ("c3", "c4"):
            row += f" {abs(study.piezo[c].voltage_v[i]):>8.3g}" if c in study.piezo else f" {'-':>8}"
        for c in ("c3", "c4"):
            row += f" {study.piezo[c].power_va[i]:>9.3g}" if c in study.piezo else f" {'-':>9}"
        print(row)
    cp = study.crosspoint_hz
    print(f"concept 3/4 cross-point: {cp:.1f} Hz" if cp is not None else
          f"concept 3/4 cross-point: none ({js.get('crosspoint_reason', '')})")
    s = js["summary"]
    if "frac_c1_torque_above_c3_c4" in s:
        print(f"concept 1 torque needs more force than min(c3, c4) over {100 * s['frac_c1_torque_above_c3_c4']:.0f} % "
              f"of the band; concept 2 over {100 * s['frac_c2_above_c3_c4']:.0f} %")
    if "median_db_c1_force_minus_c4" in s:
        print(f"median of 20 log10(F_c1_force / F_c4): {s['median_db_c1_force_minus_c4']:+.2f} dB")
    hl = js["housing_level"]
    diff_mm = abs(hl["driven_shaft_length_m"] - hl["driving_shaft_length_m"]) * 1e3
    if diff_mm == 0:
        print("housing level: the shaft lengths are equal, so the TE -> housing response is at round-off and "
              "the absolute forces, voltages and powers mean nothing; only ratios of concepts do")
    else:
        cp_eq = hl.get("equal_lengths_crosspoint_hz")
        print(f"housing level set by {hl['set_by']}: with equal shaft lengths ({hl['equal_lengths_m'] * 1e3:g} mm) "
              f"the TE -> housing response falls {hl['equal_lengths_housing_drop_db_min']:.0f} dB or more "
              f"(median {hl['equal_lengths_housing_drop_db_median']:.0f} dB), so SI, forces, voltages and powers "
              f"are set by the {diff_mm:g} mm length difference; ratios of concepts are not"
              + (f" (cross-point {cp_eq:.1f} Hz with equal lengths)" if cp_eq else ""))
    F = {c: study.force_n(c) for c in study.force}
    best = np.array(list(F))[np.argmin(np.vstack(list(F.values())), axis=0)]
    for c in F:
        frac = np.mean(best == c)
        if frac > 0:
            print(f"lowest force: {CONCEPT_TITLES[c]} over {100 * frac:.0f} % of the band")


def cmd_combine(args) -> int:
    from avc.studies.combine import COMBINABLE, check_effort, combine_study, parse_combine

    if args.combine is None:
        raise InputError(f"--effort needs --combine (two or three of {', '.join(COMBINABLE)}, e.g. c3+c4)")
    concepts = parse_combine(args.combine)
    effort = check_effort("force" if args.effort is None else args.effort)
    if args.concepts != ",".join(CONCEPTS):
        raise InputError("--combine and --concepts: give one of them (--combine names its own concepts)")
    scn = _scenario(args)
    res = combine_study(scn, concepts, effort, variant=args.variant, f_min_hz=args.f_min_hz,
                        f_max_hz=args.f_max_hz, points=args.points)
    js = {"scenario": scn.name, "variant": res.variant, "te_amplitude_m": res.te_m, "combine": res.to_dict()}
    if args.out:
        from avc.report.plots import combine_plot

        with atomic_dir(args.out) as out:        # the whole set appears at once, or none of it
            combine_plot(res, out / "combine.png")
            atomic_write_text(out / "combine.csv", _combine_csv(js["combine"]))
            atomic_write_json(out / "combine.json", js)
    if args.json:
        print(json.dumps(js, allow_nan=False))
        return 0
    _print_combine(res, js["combine"], scn)
    if args.out:
        print(f"\nwrote {args.out}/combine.json, combine.csv and combine.png")
    return 0


def _combine_csv(cj) -> str:
    buf = io.StringIO()
    wr = csv.writer(buf)
    cols = [("f_hz", cj["f_hz"])]
    for c, d in cj["forces"].items():
        cols += [(f"{c}_force_n", d["force_n"]), (f"{c}_phase_deg", d["phase_deg"]),
                 (f"{c}_weight", d["weight"]), (f"{c}_alone_force_n", d["alone_force_n"])]
    for c, d in cj["stacks"].items():
        cols += [(f"{c}_{k}", d[k]) for k in ("voltage_v", "current_a", "power_va", "stroke_m",
                                              "power_own_va", "alone_power_va")]
    cols += [(k, v) for k, v in cj["totals"].items()]
    cols += [(f"best_single_{k}", v) for k, v in cj["best_single"].items()]
    cols += [(f"ratio_{k}", v) for k, v in cj["ratios_db"].items()]
    wr.writerow([n for n, _ in cols])
    for row in zip(*[v for _, v in cols]):
        wr.writerow([x if isinstance(x, str) else ("" if x is None else f"{x:.9g}") for x in row])
    return buf.getvalue()


def _print_combine(res, cj, scn):
    f = res.f_hz
    names = res.concepts
    print(f"{'+'.join(names)} together cancelling the housing response to {res.te_m * 1e6:g} um TE "
          f"({res.variant}-coordinate variant, scenario {scn.name}); effort {res.weights_rule}")
    print("forces in N peak (torques as T/R_g); powers in VA (Eq. 19, peak amplitudes) with every force "
          "moving each stack; 'best' = best single concept of the combination acting alone (the others "
          "absent); dB = combination / best (20 log10 force, 10 log10 power)")
    marks = np.unique(np.clip(np.searchsorted(f, np.linspace(f[0], f[-1], 10)), 0, len(f) - 1))
    st = res.stack_names
    hdr = f"{'f [Hz]':>8} " + " ".join(f"{'F_' + c:>11}" for c in names)
    hdr += f" {'sum|F|':>9} {'best F':>9} {'(by)':>9} {'dB':>6}"
    if st:
        hdr += " " + " ".join(f"{'V_' + c + ' [V]':>10}" for c in st)
        hdr += " " + " ".join(f"{'W_' + c:>9}" for c in st)
        hdr += f" {'sum W':>9} {'best W':>9} {'(by)':>5} {'dB':>6}"
    print(hdr)
    r = res.ratios_db()
    bc = res.best_single_force_concept
    for i in marks:
        row = f"{f[i]:>8.1f} " + " ".join(f"{abs(res.force_n[i, j]):>11.4g}" for j in range(len(names)))
        row += f" {res.sum_force_n[i]:>9.4g} {res.best_single_force_n[i]:>9.4g} {bc[i]:>9} "
        row += f"{r['sum_force_db'][i]:>+6.2f}"
        if st:
            row += " " + " ".join(f"{abs(res.stacks[c]['voltage_v'][i]):>10.3g}" for c in st)
            row += " " + " ".join(f"{res.stacks[c]['power_va'][i]:>9.3g}" for c in st)
            row += (f" {res.sum_power_va[i]:>9.3g} {res.best_single_power_va[i]:>9.3g} "
                    f"{res.best_single_power_concept[i]:>5} {r['power_db'][i]:>+6.2f}")
        print(row)
    s = cj["summary"]
    labels = {"sum_force_db": "total force sum|F_j|", "norm2_force_db": "force 2-norm |F|_2",
              "max_force_db": "largest actuator force max|F_j|", "power_db": "total stack power sum W_j",
              "power_own_db": "total stack power, paper-style (own displacement only)"}
    print("over the band, against the best single concept:")
    for k, lab in labels.items():
        if k not in s:
            continue
        d = s[k]
        rng = ", ".join(f"{a:g}-{b:g}" for a, b in d["ranges_hz"][:6]) or "nowhere"
        if len(d["ranges_hz"]) > 6:
            rng += f", ... ({len(d['ranges_hz'])} ranges)"
        print(f"  {lab}: lower over {100 * d['frac_beats']:.0f} % of the band ({rng} Hz); "
              f"median {d['median_db']:+.2f} dB, best {d['best_db']:+.2f} dB, worst {d['worst_db']:+.2f} dB")
    share = ", ".join(f"{c} {100 * v:.0f} %" for c, v in s["force_share_median"].items())
    print(f"  work split (median share of sum|F_j|): {share}")
    if "power_share_median" in s:
        share = ", ".join(f"{c} {100 * v:.0f} %" for c, v in s["power_share_median"].items())
        print(f"  power split (median share of sum W_j): {share}")


def cmd_parametric(args) -> int:
    from avc.studies.frequency import parametric_study

    _check_variant(args.variant)
    scn = _scenario(args)
    with work_limit_in_flags({"points": "study.points"}):
        rows = parametric_study(scn, variant=args.variant, allow_large=args.allow_large)
    js = {"variant": rows[0]["variant"], "scenario": scn.name,
          "cases": [to_jsonable({k: v for k, v in r.items() if not k.startswith("_")}) for r in rows]}
    if args.out:
        from avc.report.plots import parametric_plot

        with atomic_dir(args.out) as out:        # the whole set appears at once, or none of it
            parametric_plot(rows, out)
            atomic_write_json(out / "parametric.json", js)
    if args.json:
        print(json.dumps(js, allow_nan=False))
        return 0
    print(f"parametric study ({js['variant']}-coordinate variant)")
    print(f"{'d [mm]':>7} {'K_b scale':>9} {'cross-point [Hz]':>17} {'c1_force vs c4 [dB, median]':>28}")
    for r in js["cases"]:
        cp = "none" if r["crosspoint_hz"] is None else f"{r['crosspoint_hz']:.1f}"
        print(f"{r['shaft_diameter_mm']:>7.2f} {r['bearing_stiffness_scale']:>9.2f} {cp:>17} "
              f"{r.get('median_db_c1_force_minus_c4', float('nan')):>+28.2f}")
    return 0
