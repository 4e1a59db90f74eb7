"""``avc absorber {params,slowflow,simulate}``: the internal-resonance absorber of Jin et al. 2022."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from avc.cli.common import add_allow_large_arg, parse_hz_list, work_limit_in_flags
from avc.cli.progress import Progress, add_quiet_arg
from avc.scenario import load_absorber_scenario
from avc.errors import InputError
from avc.io import atomic_dir, atomic_write_json, to_jsonable


def _scenario_args(p):
    p.add_argument("--scenario", metavar="FILE", default=None,
                   help="absorber scenario TOML (default: built-in avc/scenarios/jin2022.toml)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override one scenario value, e.g. --set absorber.c_n_s_per_m=5 (repeatable)")
    p.add_argument("--model", default=None, help="eq2 (Lagrangian Eq. 2, free pinion) or paper (Eqs. 12-13)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")


def register(sub) -> None:
    ab = sub.add_parser("absorber", help="internal-resonance absorber (Jin et al. 2022): params, slowflow, simulate",
                        description="Passive internal-resonance absorber on a gear pair (Jin, Bian, Tian, Gao, "
                                    "Machines 2022). SI inside; um at the output edge.")
    asub = ab.add_subparsers(dest="absorber_command", metavar="SUBCOMMAND")
    asub.required = True

    p = asub.add_parser("params", help="design and modal constants (omega1, k, c, Mbar, mu, kappa, v)")
    _scenario_args(p)
    p.set_defaults(func=cmd_params)

    p = asub.add_parser("slowflow", help="slow flow: Table 3, bandwidth, Figs. 3, 6, 7, 8")
    _scenario_args(p)
    p.add_argument("--sigma-min", type=float, default=-0.4, help="first detuning sigma (default -0.4)")
    p.add_argument("--sigma-max", type=float, default=0.35, help="last detuning sigma (default 0.35)")
    p.add_argument("--sigma-step", type=float, default=0.05, help="sigma step (default 0.05)")
    p.add_argument("--out", metavar="DIR", default=None, help="write slowflow.json and the PNGs of Figs. 3, 6, 7, 8")
    p.set_defaults(func=cmd_slowflow)

    p = asub.add_parser("simulate", help="time-domain cases with and without the absorber")
    _scenario_args(p)
    p.add_argument("--case", required=True, help="fig5, transient, periodic or te")
    p.add_argument("--t-end", type=float, default=None, dest="t_end",
                   help="shorten the run to this many seconds (checks after it are dropped)")
    p.add_argument("--out", metavar="DIR", default=None, help="write simulate_CASE.json, an npz and the PNGs")
    add_allow_large_arg(p)
    add_quiet_arg(p)
    p.set_defaults(func=cmd_simulate)

    p = asub.add_parser("rotor", help="the absorber on the driven gear of the FE rotor, beside the active concepts",
                        description="Absorber (absorber_on_rotor.* keys of the rotor scenario) mounted on the driven "
                                    "gear of the 75-DOF rotor, tuned to its mesh mode (~6.9 kHz) or its gear-pair "
                                    "torsion mode (~192 Hz); the housing line at each mesh frequency (dB re 1 m/s^2) "
                                    "without the absorber, with its mass locked and with it free, and its effect on "
                                    "a TE step. Passive: force and power are zero.")
    from avc.cli.common import add_scenario_args

    add_scenario_args(p)
    p.add_argument("--target-mode", default=None,
                   help="the mode it is tuned to, torsion or mesh (default: torsion, the scenario's target_mode)")
    p.add_argument("--mesh-hz", default=None,
                   help="comma-separated mesh frequencies [Hz] (default 150,300,500,800 and the tuning point, "
                        "where the absorber can work)")
    p.add_argument("--json", action="store_true", help="print the JSON result")
    p.add_argument("--out", metavar="DIR", default=None, help="write absorber_rotor.json")
    add_quiet_arg(p)
    p.set_defaults(func=cmd_rotor)


def _model(args, default):
    m = default if args.model is None else args.model
    if m not in ("eq2", "paper"):
        raise InputError(f"unknown model {m!r}; expected eq2 or paper")
    return m


def _print_json(obj):
    sys.stdout.write(json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n")


def _fmt(v, spec=".4g"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def cmd_params(args) -> int:
    from avc.studies.absorber import params_report

    model = _model(args, "eq2")
    scn = load_absorber_scenario(args.scenario, args.overrides)
    rep = params_report(scn, model)
    if args.json:
        _print_json(rep)
        return 0
    lines = [f"absorber parameters (model {model})",
             f"  {'quantity':<28}{'ours':>14}{'paper':>14}"]
    for label, k, pk in (("omega1 [rad/s]", "omega1_rad_s", "paper_omega1_rad_s"),
                         ("k = m omega1^2 [N/m]", "k_n_per_m", "paper_k_n_per_m"),
                         ("c (xi2 = 0.007) [N s/m]", "c_n_s_per_m", "paper_c_n_s_per_m"),
                         ("omega2 [rad/s]", "omega2_rad_s", None), ("Mbar [-]", "mbar", None),
                         ("mu [-]", "mu", None), ("mu_hat = mu/eps [-]", "mu_hat", None),
                         ("kappa [-]", "kappa", None), ("kappa_phys [rad/s]", "kappa_phys_rad_s", None),
                         ("v [-]", "v", None), ("xi1 from cm [-]", "xi1_from_cm", None),
                         ("x_s [m]", "x_s_m", None), ("delta_s [m]", "delta_s_m", None),
                         ("RK4 step [s]", "step_s", None)):
        lines.append(f"  {label:<28}{_fmt(rep[k], '.6g'):>14}{_fmt(rep[pk] if pk else None, '.6g'):>14}")
    lines.append(f"  linearised frequencies [rad/s]: locked {_fmt(rep['linear_locked_rad_s'][0], '.6g')}, "
                 f"free {', '.join(_fmt(v, '.6g') for v in rep['linear_free_rad_s'])}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def cmd_slowflow(args) -> int:
    from avc.report.absorber import slowflow_plots
    from avc.studies.absorber import slowflow_study

    model = _model(args, "paper")
    scn = load_absorber_scenario(args.scenario, args.overrides)
    st = dict(slowflow_study(scn, model, args.sigma_min, args.sigma_max, args.sigma_step))
    if args.out:
        with atomic_dir(args.out) as stage:      # the whole set appears at once, or none of it
            st["plots"] = [str(Path(args.out) / Path(p).name) for p in slowflow_plots(scn, st, stage)]
            atomic_write_json(stage / "slowflow.json", to_jsonable(st))
    if args.json:
        _print_json(st)
        return 0
    lines = [f"slow flow (model {model}): kappa = {st['kappa']:.5f}, v = {st['v']:.5g}, a10 = {st['a10']:g}",
             f"  {'sigma':>7}{'delta_a1 [1e-5]':>17}{'closed form':>13}{'paper T3':>10}"]
    for s, d, c, pt in zip(st["sigma"], st["delta_a1"], st["delta_a1_closed"], st["paper_table3"]):
        lines.append(f"  {s:>7.3f}{d:>17.4f}{c:>13.4f}{_fmt(pt, '.3f'):>10}")
    bw = st["bandwidth"]
    lines.append(f"  half-power band, max/2:       ({bw['half_max']['sigma1']:.4f}, {bw['half_max']['sigma2']:.4f})")
    lines.append(f"  half-power band, max/sqrt(2): ({bw['max_over_sqrt2']['sigma1']:.4f}, "
                 f"{bw['max_over_sqrt2']['sigma2']:.4f})")
    lines.append(f"  paper's band: ({st['paper_bandwidth'][0]}, {st['paper_bandwidth'][1]})")
    d = st["decay"]
    lines.append("  Fig. 6 decay rate per unit T1:  xi2 " + " ".join(f"{x:g}" for x in d["xi2"]))
    lines.append("    (i) as printed " + " ".join(f"{x:.5f}" for x in d["rate_printed"]))
    lines.append("    (ii) xi/eps    " + " ".join(f"{x:.5f}" for x in d["rate_scaled"]))
    lines.append(f"  fastest decay at xi2 = {d['optimum_printed']['xi2_closed']:.5f} (i), "
                 f"{d['optimum_scaled']['xi2_closed']:.5f} (ii); paper's best 0.007")
    if args.out:
        lines.append(f"  wrote {args.out}/slowflow.json and {len(st['plots'])} plots")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def cmd_simulate(args) -> int:
    from avc.report.absorber import simulate_outputs
    from avc.studies.absorber import CASES, simulate_case

    if args.case not in CASES:
        raise InputError(f"unknown case {args.case!r}; expected one of {', '.join(CASES)}")
    model = _model(args, "eq2")
    scn = load_absorber_scenario(args.scenario, args.overrides)
    with work_limit_in_flags({"t_end_s": "--t-end"}), \
            Progress(f"absorber {args.case}", unit="step", unit_scale=True, quiet=args.quiet) as bar:
        res = dict(simulate_case(scn, args.case, model, t_end_s=args.t_end, progress=bar if bar.active else None,
                                 allow_large=args.allow_large))
    if args.out:
        with atomic_dir(args.out) as stage:      # the whole set appears at once, or none of it
            res["files"] = [str(Path(args.out) / Path(p).name) for p in simulate_outputs(res, stage)]
            atomic_write_json(stage / f"simulate_{args.case}.json",
                              to_jsonable({k: v for k, v in res.items() if k != "_series"}))
    res.pop("_series")
    if args.json:
        _print_json(res)
        return 0
    lines = [f"absorber simulate --case {res['case']} (model {res['model']}, {res['source']}): "
             f"{res['n_runs']} runs, {res['n_steps_total']:.3g} RK4 steps, {res['wall_s']:.1f} s",
             f"  amplitude = half peak-to-peak of delta over {res['window_s'] * 1e3:g} ms ending at t [um]",
             "  without = the absorber locked to the gear (a rigid mass), with = free; the paper's numbers beside",
             f"  {'run':<14}{'t [s]':>7}{'without [um]':>14}{'with [um]':>11}{'paper w/o [um]':>16}{'paper w [um]':>14}"]
    group = None
    for r in res["rows"]:
        if r["group"] != group:                 # each reading once, in full, above its runs
            group = r["group"]
            lines.append(f"  {group}")
        lines.append(f"  {r['label']:<14}{'start':>7}{r['initial_without_um']:>14.2f}{r['initial_with_um']:>11.2f}"
                     f"{_fmt(r['paper_initial_um'], '.2f'):>16}{'-':>14}")
        for c in r["checkpoints"]:
            lines.append(f"  {'':<14}{c['t_s']:>7.3g}{c['amplitude_without_um']:>14.2f}{c['amplitude_with_um']:>11.2f}"
                         f"{_fmt(c['paper_without_um'], '.2f'):>16}{_fmt(c['paper_with_um'], '.2f'):>14}")
    lines.append(f"  primary: {res['primary']} at {res['t_eval_s']:g} s: without {res['amplitude_without_um']:.3f} um, "
                 f"with {res['amplitude_with_um']:.3f} um (paper {_fmt(res['paper_without_um'])} / "
                 f"{_fmt(res['paper_with_um'])} um)")
    lines.append("  " + res["note"])
    if args.out:
        lines.append(f"  wrote {len(res['files'])} files to {args.out}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def cmd_rotor(args) -> int:
    from pathlib import Path

    from avc.io import atomic_write_json
    from avc.studies.absorber_rotor import absorber_rotor_study, default_mesh_hz
    from avc.wording import level_change
    from avc.scenario import load_scenario

    from plant.absorber_rotor import TARGETS

    scn = load_scenario(args.scenario, args.overrides)
    mesh = None if args.mesh_hz is None else parse_hz_list(args.mesh_hz)
    if args.target_mode is not None and args.target_mode not in TARGETS:
        raise InputError(f"--target-mode: unknown target {args.target_mode!r}; allowed: {', '.join(TARGETS)}")
    if mesh is None:
        mesh = default_mesh_hz(scn, args.target_mode)
    with Progress("absorber on rotor", total=2 * len(mesh) + 2, unit="run", quiet=args.quiet) as bar:
        res = absorber_rotor_study(scn, args.target_mode, mesh, progress=bar if bar.active else None)
    res = to_jsonable(res)
    if args.out:
        atomic_write_json(Path(args.out) / "absorber_rotor.json", res)
    if args.json:
        _print_json(res)
        return 0
    print(f"absorber on the driven gear: m = {res['mass_kg'] * 1e3:g} g, r = {res['radius_m'] * 1e3:g} mm, "
          f"tuned to the {res['target_label']} at {res['target_f_hz']:.1f} Hz "
          f"(k = {res['k_n_per_m']:.4g} N/m, c = {res['c_n_s_per_m']:.4g} N s/m)")
    print("housing line, dB re 1 m/s^2: without the absorber (no mass), with its mass locked to the gear, "
          "with it free; the change, > 0 quieter")
    print(f"{'mesh [Hz]':>9} {'no mass':>9} {'locked':>9} {'free':>9}  change against no mass / against locked")
    for pnt in res["points"]:
        print(f"{pnt['mesh_hz']:>9.1f} {pnt['housing_no_mass_db']:>9.2f} {pnt['housing_locked_db']:>9.2f} "
              f"{pnt['housing_with_db']:>9.2f}  {level_change(pnt['attenuation_vs_no_mass_db'], 2)} / "
              f"{level_change(pnt['attenuation_vs_locked_db'], 4)}; stroke {pnt['absorber_stroke_max_m'] * 1e6:.4g} um")
    tr = res["transient"]
    print(f"transient ({tr['kind']}), mass locked -> free: peak {tr['locked']['peak_m_s2']:.4g} -> "
          f"{tr['with']['peak_m_s2']:.4g} m/s^2, RMS {tr['locked']['rms_m_s2']:.4g} -> {tr['with']['rms_m_s2']:.4g} "
          f"m/s^2, ring-down to 1 % {tr['locked']['ringdown_1pct_s'] * 1e3:.1f} -> "
          f"{tr['with']['ringdown_1pct_s'] * 1e3:.1f} ms")
    print(res["note"])
    return 0
