"""The report of ``avc compare``: the printed table, summary.json and summary.csv, report.md with the
plots, the scenario it ran, and the command that repeats it. Takes the :class:`Comparison` that
:func:`avc.studies.compare.run_compare` returns; computes nothing of its own."""
from __future__ import annotations

import csv
import io
from pathlib import Path

from avc.io import atomic_dir, atomic_write_json, atomic_write_text, to_jsonable
from avc.report.compare_plots import compare_plots
from avc.scenario import Scenario, to_toml
from avc.studies.compare import SHORT, Comparison
from avc.wording import level_change

COLUMNS = ("concept", "mesh_hz", "attenuation_db", "attenuation_vs_locked_db", "residual_db", "uncontrolled_db",
           "locked_db",
           "force_n", "force_fd_n",
           "voltage_v", "voltage_fd_v", "current_ma", "power_va", "converged_s", "residual_floor_db", "above_floor_db",
           "at_floor", "on_absorber_tuning", "within_limits", "why", "power_fd_va", "power_min_fd_va", "split")


def _fmt(v, spec):
    if v is None:
        width = "".join(ch for ch in spec.split(".")[0] if ch.isdigit())
        return "-".rjust(int(width)) if width else "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return format(v, spec)


def table_lines(cmp: Comparison) -> list:
    hdr = (f"{'concept':<11} {'f [Hz]':>6} {'atten [dB]':>10} {'resid [dB]':>10} {'force [N]':>10} "
           f"{'V [V]':>8} {'I [mA]':>8} {'W [VA]':>9} {'conv [s]':>8} {'floor+':>6}  limits")
    lines = ["attenuation > 0 dB: quieter (the absorber's against the rotor without it)", hdr]
    for r in cmp.rows:
        lim = "yes" if r["within_limits"] else "no: " + r["why"]
        if r["concept"] == "absorber":
            lim += f"; {level_change(r['attenuation_db'])} than without it"
        if r["concept"] != "absorber" and r["within_limits"] and not r["converged"]:
            lim += "; not converged: " + str(r["not_converged_why"])
        lines.append(f"{SHORT[r['concept']]:<11} {r['mesh_hz']:>6.1f} {_fmt(r['attenuation_db'], '10.1f')} "
                     f"{_fmt(r['residual_db'], '10.1f')} {_fmt(r['force_n'], '10.3g')} {_fmt(r['voltage_v'], '8.3g')} "
                     f"{_fmt(r['current_ma'], '8.3g')} {_fmt(r['power_va'], '9.3g')} {_fmt(r['converged_s'], '8.3f')} "
                     f"{_fmt(r.get('above_floor_db'), '6.1f')}  {lim}")
    if cmp.pairs:
        lines += pair_table_lines(cmp)
    return lines


def split_text(r) -> str:
    """'c3 0.137 N 0.189 VA; c4 0.750 N 20.7 VA' (time domain; '-' for a diverged run)."""
    out = []
    for a in r["actuators"]:
        t = f"{a['concept']} {_fmt(a['force_n'], '.3g')} N"
        if a["power_va"] is not None:
            t += f" {a['power_va']:.3g} VA"
        out.append(t)
    return "; ".join(out)


def pair_table_lines(cmp: Comparison) -> list:
    """The combinations: sums over the actuators (time domain) beside the frequency-domain min-norm
    forces (FD) and the least-power split (W min FD), then each actuator's share."""
    lines = ["", "pairs (one multichannel FxLMS, housing sensor): force = sum_j |F_j|, W = sum_j W_j of the stacks; "
             "FD = frequency-domain min-norm forces, W min = least-power split (Eq. 19)",
             f"{'pair':<11} {'f [Hz]':>6} {'atten [dB]':>10} {'resid [dB]':>10} {'force [N]':>10} {'FD [N]':>8} "
             f"{'W [VA]':>9} {'FD [VA]':>9} {'Wmin [VA]':>9} {'conv [s]':>8}  limits"]
    for r in cmp.pairs:
        lim = "yes" if r["within_limits"] else "no: " + r["why"]
        if r["within_limits"] and not r["converged"]:
            lim += "; not converged: " + str(r["not_converged_why"])
        lines.append(f"{SHORT[r['concept']]:<11} {r['mesh_hz']:>6.1f} {_fmt(r['attenuation_db'], '10.1f')} "
                     f"{_fmt(r['residual_db'], '10.1f')} {_fmt(r['force_n'], '10.3g')} {_fmt(r['force_fd_n'], '8.3g')} "
                     f"{_fmt(r['power_va'], '9.3g')} {_fmt(r['power_fd_va'], '9.3g')} "
                     f"{_fmt(r['power_min_fd_va'], '9.3g')} {_fmt(r['converged_s'], '8.3f')}  {lim}")
        for a in r["actuators"]:
            t = f"    {SHORT[a['concept']]:<9} F {_fmt(a['force_n'], '.3g')} N (FD {a['force_fd_n']:.3g} N)"
            if a["voltage_v"] is not None:
                t += (f", V {a['voltage_v']:.3g} V, I {a['current_ma']:.3g} mA, W {a['power_va']:.3g} VA "
                      f"(FD {_fmt(a['power_fd_va'], '.3g')} VA)")
            elif a["power_fd_va"] is None:
                t += ", ideal actuator (no stack modelled)"
            lines.append(t)
    if cmp.pair_verdicts:
        lines += ["", "pair verdicts:"] + [f"  - {v}" for v in cmp.pair_verdicts]
    return lines


def summary_json(cmp: Comparison) -> dict:
    """summary.json: the comparison's own JSON-ready summary (:meth:`Comparison.to_dict`)."""
    return cmp.to_dict()


def summary_csv(cmp: Comparison) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(COLUMNS)
    for r in to_jsonable(cmp.rows):
        w.writerow(["" if r.get(c) is None else r[c] for c in COLUMNS])
    for r in to_jsonable(cmp.pairs):   # the combinations: force_n, power_va are sums over the actuators
        r = dict(r, split=split_text(r))
        w.writerow(["" if r.get(c) is None else r[c] for c in COLUMNS])
    return buf.getvalue()


def write_report(cmp: Comparison, scn: Scenario, out_dir, command: str) -> list:
    """Write the report folder atomically (a failed run leaves the old folder, or none)."""
    with atomic_dir(out_dir) as tmp:
        return _write_files(cmp, scn, tmp, command)


def _write_files(cmp, scn, tmp, command) -> list:
    plots = compare_plots(cmp, tmp, piezo=scn.piezo)
    atomic_write_json(tmp / "summary.json", summary_json(cmp))
    atomic_write_text(tmp / "summary.csv", summary_csv(cmp))
    atomic_write_text(tmp / "scenario.toml", to_toml(scn))
    atomic_write_text(tmp / "report.md", report_md(cmp, plots, command))
    return sorted(p.name for p in tmp.iterdir())


def compare_report(scn: Scenario, out_dir, progress=None, **compare_kw):
    """:func:`avc.studies.compare.run_compare` and its report folder in one go, what ``avc compare``
    does: (Comparison, file names, the command that repeats it). The study runs first, then
    :func:`write_report` writes the folder atomically: a failed run leaves the old folder, or none."""
    from avc.studies.compare import run_compare

    cmp = run_compare(scn, progress=progress, **compare_kw)
    command = reproduce_command(cmp.settings, out_dir)
    return cmp, write_report(cmp, scn, out_dir, command), command


def report_md(cmp: Comparison, plots: list, command: str) -> str:
    s = cmp.settings
    lines = [f"# avc compare: actuator concepts and absorber ({s['scenario']})", "",
             f"Mesh frequencies {', '.join(f'{f:g}' for f in s['mesh_hz'])} Hz; FxLMS {s['form']} with the exact "
             f"secondary-path model, fs = {s['fs_hz']:g} Hz, {s['delay_samples']} sample(s) of computational delay, "
             f"{s['duration_s']:g} s per run, sensor SNR {s['snr_err_db']:g} dB (seed {s['seed']}); "
             f"{s['variant']}-coordinate actuation variant. Levels are peak amplitudes of the housing "
             "acceleration at the mesh line, dB re 1 m/s^2.", "",
             "## Verdicts", ""]
    lines += [f"* {v}" for v in cmp.verdicts]
    lines += ["", "## Table", "",
              "| concept | f [Hz] | attenuation [dB] | residual [dB] | force [N] | force, Eq. 13 [N] | V [V] | "
              "V, Eq. 16 [V] | I [mA] | W [VA] | converged [s] | above the noise floor [dB] | within limits |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in cmp.rows:
        lim = "yes" if r["within_limits"] else f"no ({r['why']})"
        lines.append(f"| {SHORT[r['concept']]} | {r['mesh_hz']:g} | {_fmt(r['attenuation_db'], '.1f')} | "
                     f"{_fmt(r['residual_db'], '.1f')} | {_fmt(r['force_n'], '.4g')} | {_fmt(r['force_fd_n'], '.4g')} | "
                     f"{_fmt(r['voltage_v'], '.4g')} | {_fmt(r['voltage_fd_v'], '.4g')} | {_fmt(r['current_ma'], '.3g')} | "
                     f"{_fmt(r['power_va'], '.3g')} | {_fmt(r['converged_s'], '.3f')} | "
                     f"{_fmt(r.get('above_floor_db'), '.1f')} | {lim} |")
    if cmp.pairs:
        lines += ["", "## Pairs (two actuators, one multichannel FxLMS)", "",
                  "Force = sum of |F_j|, W = sum of the stacks' W_j (time domain); FD = the frequency-domain "
                  "minimum-norm forces (and their stack power); W min = the least-power split (Eq. 19).", "",
                  "| pair | f [Hz] | attenuation [dB] | force [N] | force, FD [N] | W [VA] | W, FD [VA] | W min, FD [VA] | "
                  "split (time domain) | converged [s] | within limits |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in cmp.pairs:
            lines.append(f"| {SHORT[r['concept']]} | {r['mesh_hz']:g} | {_fmt(r['attenuation_db'], '.1f')} | "
                         f"{_fmt(r['force_n'], '.4g')} | {_fmt(r['force_fd_n'], '.4g')} | {_fmt(r['power_va'], '.3g')} | "
                         f"{_fmt(r['power_fd_va'], '.3g')} | {_fmt(r['power_min_fd_va'], '.3g')} | {split_text(r)} | "
                         f"{_fmt(r['converged_s'], '.3f')} | {'yes' if r['within_limits'] else 'no'} |")
        lines += [""] + [f"* {v}" for v in cmp.pair_verdicts]
    lines += ["", "Torques are reported as equivalent forces T/R_g. Concepts 1 and 2 have no stack model: "
              "their actuators are ideal. An attenuation > 0 dB means quieter. The absorber's attenuation is "
              "against the rotor without it (its mass included in the change); against the same mass locked "
              "to the gear (its dynamics alone) the line is "
              + ", ".join(f"{level_change(r['attenuation_vs_locked_db'], 2)} at {r['mesh_hz']:g} Hz"
                          for r in cmp.rows if r["concept"] == "absorber")
              + ".", "", "## Plots", ""]
    for name, caption in plots:
        lines += [f"### {caption}", "", f"![{caption}]({name})", ""]
    lines += ["## Repeat this run", "", "```bash", command, "```", ""]
    return "\n".join(lines)


def reproduce_command(settings: dict, out_dir) -> str:
    return (f"avc compare --scenario {Path(out_dir) / 'scenario.toml'} --mesh-hz "
            f"{','.join(f'{f:g}' for f in settings['fixed_mesh_hz'])} --duration-s {settings['duration_s']:g} "
            f"--snr-err-db {settings['snr_err_db']:g} --seed {settings['seed']} --form {settings['form']} "
            f"--absorber-target {settings['absorber_target']} --out {out_dir}")
