"""``avc paths``: the primary and secondary paths of a concept (avc.studies.paths)."""
from __future__ import annotations

import json

import numpy as np

from avc.cli.common import add_scenario_args
from avc.studies.paths import DEFAULT_TAPS


def register(sub) -> None:
    p = sub.add_parser("paths", help="primary and secondary path of a concept: frequency and impulse responses",
                       description="The primary path (TE -> housing acceleration) and the secondary path of "
                                   "each actuator of a concept, as the continuous receptance and as the sampled "
                                   "path the FxLMS loop adapts through (command held over each sample, the "
                                   "computational delay, read at the sample instants); their impulse responses.")
    add_scenario_args(p)
    p.add_argument("--concept", required=True, help="an actuation concept or a combination such as c3+c4 (required)")
    p.add_argument("--f-min-hz", type=float, default=None, help="band start [Hz] (default 100)")
    p.add_argument("--f-max-hz", type=float, default=None, help="band end [Hz] (default 1000)")
    p.add_argument("--points", type=int, default=None, help="number of frequency points (default 901)")
    p.add_argument("--taps", type=int, default=DEFAULT_TAPS, help="impulse-response length [samples] (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print the JSON result (magnitudes in dB, phases in deg)")
    p.add_argument("--out", metavar="DIR", default=None, help="write paths.json and paths.png into DIR")
    p.set_defaults(func=cmd_paths)


def cmd_paths(args) -> int:
    from avc.report.paths import write_paths_report
    from avc.scenario import load_scenario
    from avc.studies.paths import path_study

    scn = load_scenario(args.scenario, args.overrides)
    res = path_study(scn, args.concept, args.f_min_hz, args.f_max_hz, args.points, n_taps=args.taps)
    if args.out:
        write_paths_report(args.out, res)
    if args.json:
        print(json.dumps(res.to_dict(), allow_nan=False))
        return 0
    print(f"paths of {res.concept} to the {res.sensor} sensor, fs = {res.fs_hz:g} Hz, "
          f"{res.delay_samples} sample(s) of computational delay; dB re 1 (m/s^2) per input unit")
    head = f"{'f [Hz]':>8} {'TE [dB]':>8}"
    for a in res.actuators:
        head += f" {a + ' cont.':>12} {a + ' sampled':>12} {'lag [deg]':>9}"
    print(head)
    for i in np.unique(np.linspace(0, len(res.f_hz) - 1, 10).round().astype(int)):
        row = f"{res.f_hz[i]:>8.1f} {20 * np.log10(abs(res.primary_continuous[i])):>8.1f}"
        for j in range(len(res.actuators)):
            c, s = res.secondary_continuous[i, j], res.secondary_sampled[i, j]
            lag = -np.degrees(np.angle(s / c))
            row += f" {20 * np.log10(abs(c)):>12.1f} {20 * np.log10(abs(s)):>12.1f} {lag:>9.1f}"
        print(row)
    print("cont. = continuous receptance; sampled = the loop's path (ZOH and delay); lag = how far the sampled "
          "path's phase trails the receptance's")
    return 0
