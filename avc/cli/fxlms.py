"""``avc fxlms`` (one closed-loop run on a concept's rotor plant) and ``avc noise`` (SNR sweep).

Public API for other commands (compare, sweep, bench): :func:`fxlms_case` returns the JSON-ready
dict of one run, :func:`noise_sweep` the sweep. Units: SI inside; Hz, dB at the edge; torque
concepts report the equivalent force T/R_g.
"""
from __future__ import annotations

import argparse
import json
import math

from avc.cli.broadband import add_broadband_args, cmd_broadband
from avc.cli.common import add_allow_large_arg, add_scenario_args, work_limit_in_flags
from avc.cli.progress import Progress, add_quiet_arg
from avc.cli.validate import parse_snrs_db
from avc.errors import InputError
from avc.io import load_path_model
from avc.report.fxlms import write_fxlms_report, write_noise_report

from avc.studies.fxlms import CONCEPTS, DEFAULT_SNR_ERR_DB, MODEL_KINDS, fxlms_case, noise_sweep  # noqa: F401


def _float_arg(text):
    try:
        return float(text)
    except ValueError:
        raise InputError(f"expected a number, got {text!r}") from None


def _leak_arg(text):
    """'0.1' -> 0.1; '0,0.1' -> [0.0, 0.1] (one per actuator of a combination)."""
    parts = [t.strip() for t in str(text).split(",")]
    try:
        vals = [float(t) for t in parts]
    except ValueError:
        raise InputError(f"--leak: expected a number or comma-separated numbers (one per actuator), "
                         f"got {text!r}") from None
    return vals[0] if len(vals) == 1 else vals


def register(sub) -> None:
    p = sub.add_parser("fxlms", help="FxLMS closed loop on a concept's rotor plant (time domain, numba)",
                       description="Sample-by-sample FxLMS on the discrete modal rotor plant. The actuator "
                                   "command is zero-order held (a DAC); the transmission error enters as the "
                                   "exact continuous tones it is (during a run-up, --mesh-hz-end, at the "
                                   "instantaneous frequency). Housing acceleration is the error; one "
                                   "sample of computational delay. Prints attenuation per harmonic, force, "
                                   "piezo drive (c3, c4), and which actuator limit bit, if any.")
    add_scenario_args(p)
    _common(p)
    p.add_argument("--mesh-hz-end", type=_float_arg, default=None,
                   help="run-up: mesh frequency [Hz] at the end of the run, a linear ramp from --mesh-hz "
                        "(the tachometer phase follows; the exact narrowband model tracks the instantaneous "
                        "frequency). Default: none (constant speed)")
    p.add_argument("--form", default="narrowband", help="controller form: fir or narrowband (default narrowband)")
    p.add_argument("--taps", type=int, default=None,
                   help="FIR taps L, 1..4096 (default 32; fir form only: refused with --form narrowband)")
    add_broadband_args(p)
    p.add_argument("--mu", type=_float_arg, default=None,
                   help="step size, > 0 [N^2 s^4/m^2 for the plain form (weights in N, error and filtered "
                        "reference in m/s^2 and m/s^2 per N; N m for torque concepts); dimensionless mu_bar "
                        "with --normalized] (default: 0.3 x the computed stability bound)")
    p.add_argument("--normalized", action="store_true",
                   help="normalised step mu/(eps + |r_hat|^2) (default off)")
    p.add_argument("--modified", action="store_true",
                   help="the modified FxLMS (narrowband; docs/fxlms.rst): the error recomputed with the current "
                        "weights, so the path delay leaves the adaptation loop; its bound is 2/sum|Shat|^2 "
                        "(default off)")
    p.add_argument("--leak", type=_leak_arg, default=0.0,
                   help="leakage beta >= 0 [1/mu units: the weights shrink by (1 - mu beta) per sample]; for a "
                        "combination one value for all actuators or comma-separated, one per actuator in the "
                        "order of --concept (e.g. 0,0.1: an effort weight per actuator) (default 0)")
    p.add_argument("--sensors", default="housing",
                   help="comma-separated error sensors: housing first, then rotor DOF names or housing points "
                        "(docs/housing.rst) whose acceleration is a further error signal, e.g. housing,dvn4.uz "
                        "or housing,housing.dvn_out (K > 1) (default housing)")
    p.add_argument("--model", default="exact",
                   help="secondary-path model: exact, identified or online (default exact)")
    p.add_argument("--model-file", metavar="FILE", default=None,
                   help="a secondary path measured elsewhere as the model: a .csv impulse response (one column "
                        "per sensor-actuator path, one sample a row, '#' comments) or a .mat with impulse_response "
                        "(M,) or (K, J, M), or frf (per-line gains); with --model exact (default: none)")
    p.add_argument("--model-phase-error-deg", type=_float_arg, default=0.0,
                   help="phase error added to the exact model [deg] (default 0)")
    p.add_argument("--no-stability-check", action="store_true",
                   help="run a --mu above the computed bound (or a model with |phase error| >= 90 deg) "
                        "instead of refusing it (default off: refuse with exit 2)")
    p.add_argument("--snr-ref-db", type=_float_arg, default=math.inf,
                   help="reference SNR [dB]: tonal reference power / white noise power (default inf = none)")
    p.add_argument("--snr-err-db", type=_float_arg, default=DEFAULT_SNR_ERR_DB,
                   help="error-sensor SNR [dB]: uncontrolled disturbance power / white noise power (default "
                        f"{DEFAULT_SNR_ERR_DB:g}, as avc compare; inf = no sensor noise, the residual is then the "
                        "numerical floor)")
    p.add_argument("--force-limit-n", type=_float_arg, default=math.inf,
                   help="actuator saturation: |F_r| <= limit [N; for c1_torque and c2 the limit is on the "
                        "torque, in N m] (default inf = ideal actuator)")
    p.add_argument("--voltage-limit", type=_float_arg, default=None,
                   help="stack concepts c3, c4: the largest dynamic stack voltage |V| [V] about the bias. "
                        "V = (F_r + K_p x_r)/(K_p d33) (x_r the total actuator displacement) is clamped to "
                        "[-limit, +limit] at every sample, i.e. a 0..2*limit drive about a bias of limit; the "
                        "PSt1000 stack's 0-1000 V range is --voltage-limit 500. Default: none (the swing is "
                        "only checked afterwards against +-v_max/2 of the scenario, 500 V)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write fxlms.json, fxlms.npz (decimated histories), fxlms.mat (every sample: time, TE, disturbance, uncontrolled/controlled/measured error, drive) and PNG plots into DIR (atomically; default: none)")
    p.set_defaults(func=cmd_fxlms)

    p = sub.add_parser("noise", help="SNR sweep of the FxLMS loop: simulated residual vs Eq. 21",
                       description="Reference-noise and sensor-noise sweeps on a concept's plant at the "
                                   "controlled line (harmonic 1); the simulated line residual beside the Eq. 21 "
                                   "(coherence) prediction.")
    add_scenario_args(p)
    _common(p, harmonics=False)
    p.add_argument("--form", default="narrowband", help="controller form: fir or narrowband (default narrowband)")
    p.add_argument("--taps", type=int, default=None,
                   help="FIR taps L, 1..4096 (default 32; fir form only: refused with --form narrowband)")
    p.add_argument("--snrs-db", default="0,10,20,30,40", help="comma-separated SNRs [dB] (default 0,10,20,30,40)")
    p.add_argument("--seeds", type=int, default=8,
                   help="noise realisations averaged per SNR (line power mean), >= 1 (default %(default)s)")
    p.add_argument("--out", metavar="DIR", default=None, help="write noise.json and noise.png into DIR (default: none)")
    add_quiet_arg(p)
    p.set_defaults(func=cmd_noise)


# the library's parameters that size a run, as the command line names them (avc.worklimits' messages)
FLAGS = {"harmonics": "--harmonics", "taps": "--taps", "duration_s": "--duration-s", "seeds": "--seeds"}


def _common(p, harmonics: bool = True):
    p.add_argument("--concept", required=True, help=f"actuation concept, one of {', '.join(CONCEPTS)} (required)")
    p.add_argument("--mesh-hz", type=_float_arg, default=300.0, help="mesh frequency [Hz] (default 300)")
    if harmonics:
        p.add_argument("--harmonics", type=int, default=1, help="control mesh harmonics 1..N (default 1)")
    else:           # the noise study measures harmonic 1 only: the flag is refused, not ignored
        p.add_argument("--harmonics", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--duration-s", type=_float_arg, default=2.0, help="simulated time [s] (default 2)")
    p.add_argument("--seed", type=int, default=0, help="noise seed, an integer (default 0)")
    p.add_argument("--variant", default=None,
                   help="actuation variant: single or reaction (default: the scenario's, else single)")
    p.add_argument("--json", action="store_true", help="print the JSON result on stdout (default: a summary)")
    add_allow_large_arg(p)


class _NA(float):
    """A missing (null) number that any float format prints as 'n/a' of the same width."""

    def __new__(cls):
        return super().__new__(cls, math.nan)

    def __format__(self, spec):
        import re

        m = re.match(r"^(?:.?[<>=^])?[+\- ]?#?0?(\d*)", spec)
        return "n/a".rjust(int(m.group(1)) if m and m.group(1) else 0)


def _null_as_na(js):
    """``js`` with every None inside a list (a per-harmonic figure) replaced by :class:`_NA`; top-level
    None fields stay None (the text output tests them)."""
    def fix(v):
        if isinstance(v, list):
            return [_NA() if x is None else fix(x) for x in v]
        if isinstance(v, dict):
            return {k: fix(x) for k, x in v.items()}
        return v

    out = {k: fix(v) for k, v in js.items()}
    for k in ("mu", "diverged_at_s"):
        if out.get(k, 0) is None:
            out[k] = _NA()
    return out


def _check_taps(args) -> None:
    if args.taps is not None and args.form == "narrowband":
        raise InputError(f"--taps: the narrowband form has no taps (two weights per line), got --taps {args.taps}; "
                         "give --taps with --form fir only", parameter="taps")


def cmd_fxlms(args) -> int:
    from avc.scenario import load_scenario

    scn = load_scenario(args.scenario, args.overrides)
    _check_taps(args)
    if args.modified and args.reference is not None:
        raise InputError("modified: the modified FxLMS runs on the lines (narrowband), not on a broadband reference",
                         parameter="modified")
    if args.reference is not None:     # broadband, on a random TE (avc/cli/broadband.py)
        with work_limit_in_flags(FLAGS):
            return cmd_broadband(scn, args)
    with work_limit_in_flags(FLAGS):
        case = fxlms_case(scn, args.concept, args.mesh_hz, args.harmonics, args.duration_s, args.form, args.taps,
                          args.mu, args.normalized, args.leak, args.model, args.model_phase_error_deg,
                          args.snr_ref_db, args.snr_err_db, args.seed, args.variant, keep_result=True,
                          force_limit_n=args.force_limit_n, voltage_limit_v=args.voltage_limit,
                          mesh_hz_end=args.mesh_hz_end, check_stability=not args.no_stability_check,
                          sensors=tuple(x.strip() for x in str(args.sensors).split(",")),
                          allow_large=args.allow_large, time_series=bool(args.out),
                          model_response=None if args.model_file is None else load_path_model(args.model_file),
                          modified=args.modified)
    js, r = (case.data, case.run) if args.out else case
    if args.out:
        write_fxlms_report(args.out, js, r, case.time_series)
    if args.json:
        print(json.dumps(js, indent=2, allow_nan=False))
    else:
        js = _null_as_na(js)        # a null figure of a harmonic prints as n/a
        h = js["harmonics"]
        print(f"{js['concept']} ({js['variant']}), mesh {js['mesh_hz']:.1f} Hz, fs {js['fs_hz']:.0f} Hz, "
              f"{'modified ' if args.modified else ''}{js['form']} FxLMS, model {js['model']}, delay "
              f"{js['delay_samples']} sample(s), mu {js['mu']:.3g}"
              + (f" (bound {js['mu_max']:.3g})" if js["mu_max"] is not None else " (no stable bound)"))
        print(f"  {js['verdict']}")
        for i, k in enumerate(h):
            if js["diverged"]:
                print(f"  h{k}: uncontrolled {js['uncontrolled_db'][i]:7.1f} dB re 1 m/s^2; diverged at "
                      f"t = {js['diverged_at_s']:.4f} s: no residual or attenuation figure")
                continue
            fl = js["residual_floor_db"][i] if js["residual_floor_db"] else None
            floor = ("numerical floor: no sensor noise" if js["residual_floor"].startswith("numerical")
                     else f"{js['residual_floor']} floor predicted at {fl:.1f} dB" if fl is not None
                     else f"{js['residual_floor']}")
            line = (f"  h{k}: {js['uncontrolled_db'][i]:7.1f} -> {js['residual_db'][i]:7.1f} dB re 1 m/s^2 "
                    f"(attenuation {js['attenuation_db'][i]:.1f} dB, {floor})")
            if "actuators" not in js:
                line += f", force {js['force_n'][i]:.4g} N"
            if js["voltage_v"] is not None:
                line += (f", V {js['voltage_v'][i]:.4g} V (paper's x_r=H_rr F_r: {js['voltage_fd_v'][i]:.4g} V), "
                         f"I {js['current_a'][i]:.4g} A, {js['power_va'][i]:.4g} VA")
            print(line)
        for line in multichannel_lines(js):
            print(line)
        why = [f"{k} limit bit" for k in js["saturation"]]
        if "piezo_verdict" in js:
            why.append(f"piezo: {js['piezo_verdict']}")
        print(f"  within limits: {js['within_limits']}" + (f" ({'; '.join(why)})" if why else ""))
    return 0


def multichannel_lines(js) -> list:
    """The text summary of a combination (``actuators`` in the JSON) and of further sensors: per actuator
    and harmonic the force, stack voltage, current and apparent power; the totals; per sensor the levels."""
    lines = []
    h = js["harmonics"]
    for s in js.get("sensors", [])[1:]:
        for i, k in enumerate(h):
            res = s["residual_db"][i]
            lines.append(f"  sensor {s['sensor']} h{k}: {s['uncontrolled_db'][i]:7.1f} -> "
                         + ("diverged" if res is None else f"{res:7.1f} dB re 1 m/s^2 (attenuation "
                                                           f"{s['attenuation_db'][i]:.1f} dB)"))
    if "actuators" not in js:
        return lines
    if js.get("model_eigs"):
        ev = "; ".join(f"h{k}: " + ", ".join(f"{e['re']:.3g}{e['im']:+.3g}j" for e in es)
                       for k, es in zip(h, js["model_eigs"]))
        lines.append(f"  eigenvalues of Shat^H S (all nonzero ones need Re > 0): {ev}")
    if js["diverged"]:
        return lines
    for a in js["actuators"]:
        unit = "N (torque / R_g)" if a["force_reported_as"] != "force" else "N"
        lines.append(f"  actuator {a['concept']} (leak {a['leak']:.3g}), stroke {a['stroke_m'] * 1e6:.3g} um:")
        for i, k in enumerate(h):
            line = f"    h{k}: force {a['force_n'][i]:.4g} {unit}"
            if a["voltage_v"] is not None:
                line += (f", V {a['voltage_v'][i]:.4g} V, I {a['current_a'][i] * 1e3:.4g} mA, "
                         f"W {a['power_va'][i]:.4g} VA")
            else:
                line += ", no stack modelled (ideal actuator)"
            lines.append(line)
        if a.get("piezo_verdict"):
            lines.append(f"    piezo: {a['piezo_verdict']}")
    t = js["totals"]
    for i, k in enumerate(h):
        line = f"  totals h{k}: sum |F_j| {t['force_n'][i]:.4g} N"
        if any(a["power_va"] is not None for a in js["actuators"]):
            line += f", sum W_j {t['power_va'][i]:.4g} VA (stacks)"
        lines.append(line)
    return lines


def cmd_noise(args) -> int:
    from avc.scenario import load_scenario

    scn = load_scenario(args.scenario, args.overrides)
    if args.harmonics is not None:
        raise InputError("--harmonics: the noise study measures the controlled line, harmonic 1, only; leave "
                         "--harmonics out (avc fxlms --harmonics N runs several lines)", parameter="harmonics")
    _check_taps(args)
    snrs = parse_snrs_db(args.snrs_db)
    n_runs = 2 * len(snrs) * max(int(args.seeds), 0)
    with work_limit_in_flags(FLAGS), Progress("avc noise", total=n_runs, unit="run", quiet=args.quiet) as bar:
        js = noise_sweep(scn, args.concept, args.mesh_hz, snrs, args.duration_s, args.form, args.taps, args.seed,
                         args.variant, seeds=args.seeds, progress=bar if bar.active else None,
                         allow_large=args.allow_large)
    if args.out:
        write_noise_report(args.out, js)
    if args.json:
        print(json.dumps(js, indent=2, allow_nan=False))
    else:
        print(f"{js['concept']}, mesh {js['mesh_hz']:.1f} Hz, {js['form']}, {js['seeds']} seed(s): {js['note']}")

        def _f(x):
            return "   n/a" if x is None else f"{x:7.1f}"
        for r in js["rows"]:
            ci = r["residual_ci95_db"]
            ci_txt = f" [95 %: {ci[0]:.1f} to {ci[1]:.1f}]" if ci else ""
            print(f"  {r['noise']:9s} SNR {r['snr_db']:5.1f} dB: simulated {_f(r['residual_db'])} dB{ci_txt}, "
                  f"Eq. 21 per bin {_f(r['eq21_db'])} dB, loop {_f(r['loop_db'])} dB "
                  f"(simulated - loop {_f(r['difference_db'])} dB)"
                  + (f", drawn m2 bin {_f(r['realised_noise_db'])} dB" if r["realised_noise_db"] is not None else "")
                  + (" DIVERGED" if r["diverged"] else ""))
    return 0
