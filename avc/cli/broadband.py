"""``avc fxlms --reference te|noise|DOF``: broadband FIR FxLMS on the rotor with a random TE
(:func:`avc.studies.broadband.broadband_case`), its figures and limits printed or as JSON, and with
``--out DIR`` broadband.json and broadband.png written there."""
from __future__ import annotations

import json

from avc.errors import InputError


def _pair_arg(text):
    """'100,400' -> [100.0, 400.0] (a list: avc.cli.validate checks it entry by entry)."""
    parts = [t.strip() for t in str(text).split(",")]
    try:
        lo, hi = (float(t) for t in parts)
    except ValueError:
        raise InputError(f"expected two comma-separated frequencies LO,HI [Hz], got {text!r}") from None
    return [lo, hi]


def add_broadband_args(p) -> None:
    """The broadband options of ``avc fxlms``."""
    p.add_argument("--reference", default=None, metavar="te|noise|DOF",
                   help="broadband FIR FxLMS on a TE with a random part: the reference is the TE (te), its "
                        "random part alone (noise) or the acceleration at a rotor DOF such as dvn4.uz, with "
                        "the actuators' contribution removed by the exact path model. Without it the loop "
                        "runs on the mesh lines")
    p.add_argument("--band", type=_pair_arg, default=None, metavar="LO,HI",
                   help="with --reference: also report the attenuation, Wiener optimum and coherence limit in "
                        "this band [Hz]")
    p.add_argument("--te-random-rms-m", type=float, default=1e-7,
                   help="with --reference: RMS of the TE's random part [m], band 50..2000 Hz, seeded by --seed "
                        "(default %(default)g)")


def cmd_broadband(scn, args) -> int:
    """Run :func:`avc.studies.broadband.broadband_case` with the command's options; print a summary or JSON."""
    from avc.io import to_jsonable
    from avc.studies.broadband import broadband_case
    from avc.studies.fxlms import DEFAULT_TAPS

    if args.form != "fir":
        raise InputError("a broadband reference needs --form fir", parameter="reference")
    case = broadband_case(scn, args.concept, reference=args.reference, te_random_rms_m=args.te_random_rms_m,
                          mesh_hz=args.mesh_hz, duration_s=args.duration_s, taps=args.taps or DEFAULT_TAPS, mu=args.mu,
                          normalized=args.normalized, leak=args.leak, snr_ref_db=args.snr_ref_db,
                          snr_err_db=args.snr_err_db,
                          band_hz=None if args.band is None else tuple(args.band), seed=args.seed,
                          allow_large=args.allow_large)
    js = to_jsonable(case.to_dict())
    js.pop("weights", None)
    if args.out:
        from avc.report.broadband import write_broadband_report

        write_broadband_report(args.out, js, case.run, error_unit="m/s^2")   # the housing's acceleration
    if args.json:
        print(json.dumps(js, indent=2, allow_nan=False))
        return 0
    r = case.run.limits
    print(f"{case.concept}, mesh {case.mesh_hz:.1f} Hz, fs {r.fs_hz:.0f} Hz, broadband FIR FxLMS, L {r.taps}, "
          f"model {r.model}, reference {case.reference}, mu {r.mu:.3g} (bound {r.mu_max:.3g})")
    print(f"  TE random part {case.te_random_rms_m:.3g} m RMS in {case.te_band_hz[0]:g}..{case.te_band_hz[1]:g} Hz; "
          f"reference neutralisation: {case.neutralisation}")
    print(f"  {r.verdict}")
    print(f"  with {r.taps // 2} more taps of look-ahead the Wiener optimum is "
          f"{r.wiener_lookahead_attenuation_db:.1f} dB (the gap is the cost of causality)")
    if r.band_hz is not None and not r.diverged:
        print(f"  {r.band_hz[0]:g}..{r.band_hz[1]:g} Hz: FxLMS {r.band_attenuation_db:.1f} dB, Wiener "
              f"{r.band_wiener_attenuation_db:.1f} dB, coherence limit {r.band_coherence_limit_db:.1f} dB")
    print(f"  bound: {r.bound_rule}")
    return 0
