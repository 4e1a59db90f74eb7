"""``avc modes``, ``avc concepts``, ``avc parametric``: the plant and the frequency-domain study."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from avc.cli import add_scenario_args
from avc.errors import InputError
from avc.io import atomic_write_json, atomic_write_text, to_jsonable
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
    p.add_argument("--variant", default=None, help="single (paper, default) or reaction (force pair on housing)")
    p.add_argument("--concepts", default=",".join(CONCEPTS),
                   help=f"comma-separated subset of {','.join(CONCEPTS)} (default: all)")
    p.add_argument("--out", metavar="DIR", default=None, help="write concepts.json, concepts.csv and the plots")
    p.add_argument("--json", action="store_true", help="print the JSON result")
    p.set_defaults(func=cmd_concepts)

    p = sub.add_parser("parametric", help="cross-point against shaft diameter and bearing stiffness (Fig. 14)",
                       description="Shaft diameter 6.35 / 9.52 / 12.7 mm and bearing stiffness x0.5 / x2.")
    add_scenario_args(p)
    p.add_argument("--variant", default=None, help="single (default) or reaction")
    p.add_argument("--out", metavar="DIR", default=None, help="write parametric.json and fig14_parametric.png")
    p.add_argument("--json", action="store_true", help="print the JSON result")
    p.set_defaults(func=cmd_parametric)


def _scenario(args):
    return load_scenario(args.scenario, args.overrides)


def _check_variant(v):
    if v is not None and v not in VARIANTS:
        raise InputError(f"--variant: unknown variant {v!r}; allowed: {', '.join(VARIANTS)}")


def cmd_modes(args) -> int:
    from avc.frequency import RotorFRF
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
    from avc.frequency import band_summary, concept_study, housing_level_origin, study_json

    _check_variant(args.variant)
    scn = _scenario(args)
    concepts = tuple(c.strip() for c in args.concepts.split(",") if c.strip())
    for c in concepts:
        if c not in CONCEPTS:
            raise InputError(f"--concepts: unknown concept {c!r}; allowed: {', '.join(CONCEPTS)}")
    if not concepts:
        raise InputError(f"--concepts: give at least one of {', '.join(CONCEPTS)}")
    study = concept_study(scn, args.f_min_hz, args.f_max_hz, args.points, args.variant, concepts)
    js = to_jsonable(study_json(study))
    js["scenario"] = scn.name
    js["summary"] = band_summary(study)
    js["housing_level"] = to_jsonable(housing_level_origin(scn, study))
    if args.out:
        from avc.plots import study_plots

        out = Path(args.out)
        study_plots(study, out)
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


def cmd_parametric(args) -> int:
    from avc.frequency import parametric_study

    _check_variant(args.variant)
    scn = _scenario(args)
    rows = parametric_study(scn, variant=args.variant)
    js = {"variant": rows[0]["variant"], "scenario": scn.name,
          "cases": [to_jsonable({k: v for k, v in r.items() if not k.startswith("_")}) for r in rows]}
    if args.out:
        from avc.plots import parametric_plot

        parametric_plot(rows, args.out)
        atomic_write_json(Path(args.out) / "parametric.json", js)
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
