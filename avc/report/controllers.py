"""The report of the controller benchmarks (:func:`avc.studies.controllers.controller_benchmark`): a table
and a heat map (variant x condition) per measure, convergence curves of chosen cells, the theory beside
the measured time constants, the robustness edges and verdicts in words computed from the numbers."""
from __future__ import annotations

import json
import math

import numpy as np

from avc.io import atomic_dir, atomic_savefig, atomic_write_json, atomic_write_text

# measure -> (label, unit) of its table and heat map
MEASURES = {
    "converged_s": ("convergence time (within 1 dB of the final level)", "s"),
    "tau_fit_s": ("time constant fitted to the line envelope", "s"),
    "attenuation_db": ("steady attenuation at the line", "dB"),
    "rms_attenuation_db": ("steady RMS attenuation (all frequencies)", "dB"),
    "misadjustment": ("misadjustment under sensor noise: physical error power / sensor-noise power", "1"),
    "force_peak_n": ("peak actuator force", "N"),
    "force_rms_n": ("RMS actuator force over the steady tail", "N"),
    "power_va": ("stack apparent power", "VA"),
}
SAME_SPEED = 1.2        # time constants within this ratio: "the same rate"
SAME_EFFORT = 1.1       # RMS forces within this ratio: "the same effort"
THEORY_REL = 0.2        # a measured time constant "agrees" with a prediction within this fraction
LEAK_DB = 0.5           # a leak's attenuation "agrees" with its closed form within this [dB]
RULE_DEG = (80.0, 100.0)   # the 90 deg rule's band for the edge at small mu
SPEED_CONDITION = "phase-60"   # the condition the speeds are compared at (else the nominal one)
UPDATE_REFERENCE = "fxlms-nb"   # the variant another update (Variant.update) is compared with


def _fmt(v, digits=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:.{digits}g}"


def _speed(cell):
    """A cell's time constant [s]: the fitted one, else the convergence time; None when it grew."""
    if cell is None or not cell.applies or cell.grew:
        return None
    return cell.tau_fit_s if cell.tau_fit_s is not None else cell.converged_s


def _cells(bench):
    return {(c.variant, c.condition): c for c in bench.cells}


def speed_verdicts(bench) -> list:
    """Each variant against the first at SPEED_CONDITION (else "nominal"): "A converges 2.3x faster than B"."""
    names = [v["name"] for v in bench.variants]
    conds = [c["name"] for c in bench.conditions]
    cond = SPEED_CONDITION if SPEED_CONDITION in conds else "nominal"
    cells = _cells(bench)
    ref = names[0]
    out = []
    for name in names[1:]:
        a, b = _speed(cells.get((name, cond))), _speed(cells.get((ref, cond)))
        if a is None or b is None:
            why = f"{name if a is None else ref} has no time constant there (it grew, or the condition does not apply)"
            out.append(f"{name} and {ref} at {cond}: not compared: {why}.")
            continue
        r = b / a
        if r >= SAME_SPEED:
            out.append(f"{name} converges {r:.1f}x faster than {ref} at {cond} (time constant {a:.3g} s against "
                       f"{b:.3g} s).")
        elif r <= 1.0 / SAME_SPEED:
            out.append(f"{name} converges {1.0 / r:.1f}x slower than {ref} at {cond} (time constant {a:.3g} s "
                       f"against {b:.3g} s).")
        else:
            out.append(f"{name} and {ref} converge at the same rate within {SAME_SPEED - 1:.0%} at {cond} "
                       f"({a:.3g} s and {b:.3g} s).")
    return out


def _predicted_tau(cell):
    """The envelope's predicted time constant [s]: the adaptation pole's, or the model's start-up transient
    (``tau_path_s``, the modified update) where that is slower; None without an adaptation pole."""
    if cell.tau_eigen_s is None:
        return None
    return max(cell.tau_eigen_s, cell.tau_path_s) if cell.tau_path_s is not None else cell.tau_eigen_s


def update_verdicts(bench, reference: str = UPDATE_REFERENCE) -> list:
    """Each variant with another update than FxLMS (``Variant.update``) against ``reference`` under every
    condition where both converged: "mfxlms-nb converges 3.1x faster than fxlms-nb at phase-60 (...)", the ratio
    of their time constants (:func:`_speed`: fitted to the line envelope, else the convergence time) beside the
    ratio the theory predicts (:func:`_predicted_tau`: the adaptation poles, or the slower start-up transient
    of the modified update's model)."""
    names = [v["name"] for v in bench.variants]
    if reference not in names:
        return []
    cells = _cells(bench)
    desc = {c["name"]: c.get("description", "") for c in bench.conditions}
    out = []
    for v in bench.variants:
        if v.get("update", "fxlms") == "fxlms":
            continue
        name = v["name"]
        for cond in [c["name"] for c in bench.conditions]:
            mine, ref = cells.get((name, cond)), cells.get((reference, cond))
            if mine is None or ref is None or not (mine.applies and ref.applies):
                continue
            where = f"{cond} ({desc[cond]})" if desc[cond] else cond
            a, b = _speed(mine), _speed(ref)
            if a is None or b is None:
                who = " and ".join(n for n, x in ((name, a), (reference, b)) if x is None)
                out.append(f"{name} and {reference} at {where}: not compared: {who} has no time constant there (it "
                           f"grew).")
                continue
            r = b / a
            words = f"{r:.1f}x faster" if r >= 1.0 else f"{1.0 / r:.1f}x slower"
            th = ""
            pred = _predicted_tau(mine)
            if pred is not None and ref.tau_eigen_s is not None:
                rt = ref.tau_eigen_s / pred
                how = ("the exact loops' adaptation poles" if pred == mine.tau_eigen_s else
                       f"its model's start-up transient (slower than its adaptation pole, {mine.tau_eigen_s:.3g} s) "
                       f"and the reference's adaptation pole")
                words_t = f"{rt:.1f}x faster" if rt >= 1.0 else f"{1.0 / rt:.1f}x slower"
                th = f"; {how} predict {words_t} (tau {pred:.3g} s against {ref.tau_eigen_s:.3g} s)"

            out.append(f"{name} converges {words} than {reference} at {where} (time constant {a:.3g} s against "
                       f"{b:.3g} s{th}).")
    return out


def effort_verdicts(bench) -> list:
    """Each variant's steady RMS force at nominal against the first variant's (and the attenuation it buys)."""
    names = [v["name"] for v in bench.variants]
    cells = _cells(bench)
    ref = cells.get((names[0], "nominal"))
    out = []
    if ref is None or ref.force_rms_n is None:
        return out
    for name in names[1:]:
        c = cells.get((name, "nominal"))
        if c is None or c.force_rms_n is None or c.attenuation_db is None or ref.attenuation_db is None:
            continue
        r = c.force_rms_n / ref.force_rms_n
        att = f"for {c.attenuation_db:.1f} dB against {ref.attenuation_db:.1f} dB"
        if r >= SAME_EFFORT:
            out.append(f"{name} needs {r:.2f}x the RMS force of {names[0]} at nominal ({att}).")
        elif r <= 1.0 / SAME_EFFORT:
            out.append(f"{name} needs {r:.2f}x the RMS force of {names[0]} at nominal, less ({att}).")
        else:
            out.append(f"{name} and {names[0]} need the same RMS force within {SAME_EFFORT - 1:.0%} at nominal "
                       f"({att}).")
    return out


def robustness_verdicts(bench) -> list:
    """Per condition other than nominal: which variants grew (the envelope ends above the uncontrolled
    line, still rising) or diverged."""
    out = []
    for cond in [c["name"] for c in bench.conditions][1:]:
        cells = [c for c in bench.cells if c.condition == cond and c.applies]
        bad = [c.variant + (" (diverged)" if c.diverged else "") for c in cells if c.grew]
        if not cells:
            continue
        if bad:
            out.append(f"at {cond}, {len(bad)} of {len(cells)} variants do not converge: {', '.join(bad)}.")
        else:
            out.append(f"at {cond}, every variant converges ({len(cells)}).")
    return out


def theory_verdicts(bench) -> list:
    """How many narrowband cells' fitted time constants lie within THEORY_REL of each prediction, and the
    leak's closed form."""
    out = []
    pairs = [(c, c.tau_fit_s) for c in bench.cells if c.tau_fit_s is not None]
    for field, what in (("tau_eigen_s", "the exact loop's adaptation pole"),
                        ("tau_small_mu_s", "the first-order (small-mu) formula"),
                        ("predicted", "the predicted envelope (the adaptation pole, or the modified update's slower "
                                      "model start-up)")):
        get = _predicted_tau if field == "predicted" else (lambda c, f=field: getattr(c, f))
        if field == "predicted" and not any(c.tau_path_s is not None for c, _ in pairs):
            continue
        judged = [(c, t) for c, t in pairs if get(c) is not None]
        if not judged:
            continue
        ok = [c for c, t in judged if abs(t / get(c) - 1.0) <= THEORY_REL]
        worst = max(judged, key=lambda ct: abs(ct[1] / get(ct[0]) - 1.0))
        dev = worst[1] / get(worst[0]) - 1.0
        out.append(f"the fitted time constant lies within {THEORY_REL:.0%} of {what} in {len(ok)} of {len(judged)} "
                   f"cells (largest deviation {dev:+.0%}, {worst[0].variant} at {worst[0].condition}).")
    after = [(c, c.tau_after_fit_s) for c in bench.cells if c.tau_after_fit_s is not None]
    for field, what in (("tau_after_eigen_s", "the exact loop's adaptation pole"),
                        ("tau_after_theory_s", "the small-mu formula")):
        judged = [(c, t) for c, t in after if getattr(c, field) is not None]
        if not judged:
            continue
        ok = [c for c, t in judged if abs(t / getattr(c, field) - 1.0) <= THEORY_REL]
        worst = max(judged, key=lambda ct: abs(ct[1] / getattr(ct[0], field) - 1.0))
        dev = worst[1] / getattr(worst[0], field) - 1.0
        out.append(f"after a change during the run (mesh step, drift) the re-convergence's time constant lies within "
                   f"{THEORY_REL:.0%} of {what} with the model error the change leaves in {len(ok)} of {len(judged)} "
                   f"cells (largest deviation {dev:+.0%}, {worst[0].variant} at {worst[0].condition}).")
    mis = [c for c in bench.cells if c.misadjustment is not None and c.misadjustment_theory is not None]
    if mis:
        ratios = [c.misadjustment / c.misadjustment_theory for c in mis]
        out.append(f"misadjustment under sensor noise: measured / first-order a/cos(phi) = "
                   f"{min(ratios):.2f}-{max(ratios):.2f} in {len(mis)} cells (the first-order form neglects the "
                   f"update's double-frequency terms).")
    for c in bench.cells:
        if c.attenuation_theory_db is None or c.attenuation_db is None:
            continue
        if c.grew:      # the closed form is the fixed point of a loop that converges
            out.append(f"{c.variant} at {c.condition}: grew, so the leak's closed form "
                       f"({c.attenuation_theory_db:.1f} dB) is not reached.")
            continue
        d = c.attenuation_db - c.attenuation_theory_db
        verb = "agrees with" if abs(d) <= LEAK_DB else "departs from"
        out.append(f"{c.variant} at {c.condition}: attenuation {c.attenuation_db:.1f} dB {verb} the leak's closed "
                   f"form {c.attenuation_theory_db:.1f} dB ({d:+.2f} dB; threshold {LEAK_DB} dB).")
    return out


def edge_verdicts(bench) -> list:
    out = []
    for e in bench.edges:
        if e.edge_deg is None:
            lo, hi = e.bracket_deg
            out.append(f"{e.variant}: no edge between {lo:.3g} and {hi:.3g} deg of phase error (it either fails at "
                       f"{lo:.3g} or holds at {hi:.3g} deg).")
            continue
        th = "" if e.theory_deg is None else f", beside {e.theory_deg:.1f} deg for the exact loop"
        if e.leak:     # a leak adds mu beta to the decay rate: the edge moves past 90 deg by design
            rule = ("past 90 deg, where the leak moves it" if e.edge_deg > 90.0
                    else "not past 90 deg, though a leak moves the edge beyond it")
        elif RULE_DEG[0] < e.edge_deg < RULE_DEG[1]:
            rule = "the 90 deg rule holds"
        else:
            rule = f"outside {RULE_DEG[0]:g}-{RULE_DEG[1]:g} deg: not the 90 deg rule"
        out.append(f"{e.variant} stops converging at {e.edge_deg:.1f} deg of model phase error (bisection, "
                   f"{e.converged_deg:.1f}-{e.diverged_deg:.1f} deg{th}): {rule}.")
    return out


def verdicts(bench) -> list:
    """Every verdict, in words, each computed from the numbers with the thresholds above."""
    return (speed_verdicts(bench) + update_verdicts(bench) + effort_verdicts(bench) + robustness_verdicts(bench)
            + theory_verdicts(bench) + edge_verdicts(bench))


def measure_table(bench, measure: str) -> list:
    """Markdown lines: variants down, conditions across, ``measure`` in each cell ("n/a": does not apply)."""
    conds = [c["name"] for c in bench.conditions]
    cells = _cells(bench)
    lines = ["| variant | " + " | ".join(conds) + " |", "|---" * (len(conds) + 1) + "|"]
    for v in [v["name"] for v in bench.variants]:
        row = []
        for c in conds:
            cell = cells[(v, c)]
            row.append("n/a" if not cell.applies else _fmt(getattr(cell, measure)) + (" (grew)" if cell.grew else ""))
        lines.append(f"| {v} | " + " | ".join(row) + " |")
    return lines


def heatmap_figure(bench, measure: str):
    """The heat map of ``measure`` (variants x conditions; blank where None), values written in the cells."""
    from avc.report.plots import subplots

    label, unit = MEASURES[measure]
    g = bench.grid(measure)
    vn = [v["name"] for v in bench.variants]
    cn = [c["name"] for c in bench.conditions]
    fig, ax = subplots(figsize=(1.2 + 1.1 * len(cn), 1.2 + 0.45 * len(vn)))
    im = ax.imshow(np.ma.masked_invalid(g), aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(cn)), cn, rotation=35, ha="right")
    ax.set_yticks(range(len(vn)), vn)
    ax.set_title(label, fontsize=9)
    fig.colorbar(im, ax=ax, label=f"{measure} [{unit}]")
    for i in range(len(vn)):
        for j in range(len(cn)):
            if np.isfinite(g[i, j]):
                ax.text(j, i, _fmt(float(g[i, j])), ha="center", va="center", fontsize=7, color="w")
    fig.tight_layout()
    return fig


def curve_cells(bench) -> list:
    """The cells whose convergence curves are drawn: every variant at nominal and at SPEED_CONDITION."""
    conds = [c["name"] for c in bench.conditions]
    want = ["nominal"] + ([SPEED_CONDITION] if SPEED_CONDITION in conds else [])
    return [c for c in bench.cells if c.condition in want and c.applies and c.curve_t_s]


def curves_figure(bench, cells=None):
    """The line level of sensor 0 against time [s] for ``cells`` (default :func:`curve_cells`), one panel
    per condition."""
    from avc.report.plots import legend_outside, subplots

    cells = curve_cells(bench) if cells is None else list(cells)
    conds = list(dict.fromkeys(c.condition for c in cells))
    fig, axes = subplots(len(conds), 1, figsize=(7.5, 2.6 * len(conds)), squeeze=False, sharex=True)
    for ax, cond in zip(axes[:, 0], conds):
        for c in cells:
            if c.condition == cond:
                ax.plot(c.curve_t_s, c.curve_db, label=c.variant)
        ax.set_title(cond, fontsize=9)
        ax.set_ylabel("line level [dB re 1 m/s^2]")
        legend_outside(ax)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def theory_lines(bench) -> list:
    lines = ["| variant | condition | tau fitted [s] | tau small-mu [s] | tau exact loop [s] | "
             "tau model start-up [s] | attenuation [dB] | leak closed form [dB] | misadjustment | a/cos(phi) |",
             "|---" * 10 + "|"]
    for c in bench.cells:
        if c.tau_small_mu_s is None and c.tau_eigen_s is None and c.attenuation_theory_db is None:
            continue
        lines.append(f"| {c.variant} | {c.condition} | {_fmt(c.tau_fit_s)} | {_fmt(c.tau_small_mu_s)} | "
                     f"{_fmt(c.tau_eigen_s)} | {_fmt(c.tau_path_s)} | {_fmt(c.attenuation_db)} | "
                     f"{_fmt(c.attenuation_theory_db)} | {_fmt(c.misadjustment)} | {_fmt(c.misadjustment_theory)} |")
    return lines


def change_lines(bench) -> list:
    """The cells whose loop changes during the run (a mesh step, a drift): the re-convergence after the change
    beside the narrowband theory with the model error the change leaves."""
    lines = ["| variant | condition | change at [s] | rho | psi [deg] | tau after, fitted [s] | "
             "tau after, theory [s] | 20 dB recovery [s] | theory [s] |", "|---" * 9 + "|"]
    for c in bench.cells:
        if c.change_s is None:
            continue
        lines.append(f"| {c.variant} | {c.condition} | {_fmt(c.change_s)} | {_fmt(c.model_error_rho)} | "
                     f"{_fmt(c.model_error_psi_deg)} | {_fmt(c.tau_after_fit_s)} | {_fmt(c.tau_after_theory_s)} | "
                     f"{_fmt(c.recovered_after_s)} | {_fmt(c.recovered_theory_s)} |")
    return lines if len(lines) > 2 else []


def report_md(bench, figures: dict) -> str:
    s = bench.settings
    out = ["# avc controllers: FxLMS variants under the conditions that break them", "",
           f"Concept {s['concept']}, mesh frequency {s['mesh_hz']:g} Hz, {s['duration_s']:g} s per cell, seed "
           f"{s['seed']}. Each variant's step size is fixed on the exact model (its mu_fraction of its update's "
           "own bound: FxLMS the closed loop's poles, the modified update 2/sum|Shat|^2) and "
           "kept under every condition. 'grew': the line's envelope ends at or above the uncontrolled line and still rises.", "",
           "## Verdicts", ""] + [f"* {v}" for v in verdicts(bench)] + ["", "## Variants", "",
                                                                       "| name | form | update | normalised | "
                                                                       "leak for [dB] | lines | model | concept | "
                                                                       "mu_fraction | description |", "|---" * 10 + "|"]
    for v in bench.variants:
        out.append(f"| {v['name']} | {v['form']} | {v.get('update', 'fxlms')} | {_fmt(v['normalized'])} | "
                   f"{_fmt(v['leak_db'])} | {v['harmonics']} | {v['model']} | {v['concept'] or s['concept']} | "
                   f"{v['mu_fraction']:g} | {v['description']} |")
    out += ["", "## Conditions", ""] + [f"* **{c['name']}**: {c['description']}" for c in bench.conditions]
    for m, (label, unit) in MEASURES.items():
        out += ["", f"## {label} [{unit}]", ""] + measure_table(bench, m)
        if m in figures:
            out += ["", f"![{m}]({figures[m]})"]
    out += ["", "## Theory beside the measured numbers", "",
            "Narrowband cells with the model given (exact or perturbed), constant speed: the small-mu time constant "
            "1/(a cos phi + mu beta) with a = mu_eff |S||Shat|/2, and -1/ln(rho) of the exact loop's adaptation "
            "pole (with the leak: notch poles at (1 - mu beta) e^{+-jw}); the leak's closed form "
            "20 log10|1 + conj(Shat) S/(2 beta)|; the first-order "
            "misadjustment a/cos(phi) under sensor noise. The modified update (mfxlms-nb) adds the start-up "
            "transient of its FIR model (tau model start-up): its envelope is predicted to decay with the slower "
            "of that and its own loop's adaptation pole.", ""] + theory_lines(bench)
    changes = change_lines(bench)
    if changes:
        out += ["", "## After a change during the run (mesh step, drift)", "",
                "The loop's model error after the change is S_after/Shat = rho e^{j psi} at line 1 (a mesh step: the "
                "model is scheduled on the tachometer, rho = 1, psi = 0 at the new line; a drift: S_after/S_before, "
                "the model staying nominal). Theory: the small-mu time constant 1/(a rho cos psi + mu beta), "
                "a = mu_eff |Shat|^2/2, and the 20 dB recovery 20/8.69 of it; measured: the line envelope after "
                "the change (fitted, and from its peak to 20 dB below).", ""] + changes
    if "curves" in figures:
        out += ["", "## Convergence curves", "", f"![curves]({figures['curves']})"]
    out += ["", "## Robustness edge (model phase error)", "", "| variant | edge [deg] | converged at [deg] | "
            "grew at [deg] | exact loop [deg] | runs |", "|---|---|---|---|---|---|"]
    for e in bench.edges:
        out.append(f"| {e.variant} | {_fmt(e.edge_deg, 4)} | {_fmt(e.converged_deg, 4)} | {_fmt(e.diverged_deg, 4)} | "
                   f"{_fmt(e.theory_deg, 4)} | {e.runs} |")
    out += ["", "## Not covered", ""] + [f"* {x}" for x in bench.not_covered]
    return "\n".join(out) + "\n"


def write_report(bench, out_dir) -> list:
    """report.md, controllers.json (the cells: the same for the same matrix), timing.json (the cost),
    a heat map per measure and the convergence curves, written as one folder (avc.io.atomic_dir; files
    already there, such as the journal, are kept). Returns the file names."""
    with atomic_dir(out_dir) as tmp:
        figures = {}
        for m in MEASURES:
            if np.any(np.isfinite(bench.grid(m))):
                name = f"heatmap_{m}.png"
                atomic_savefig(heatmap_figure(bench, m), tmp / name, dpi=110)
                figures[m] = name
        if curve_cells(bench):
            atomic_savefig(curves_figure(bench), tmp / "curves.png", dpi=110)
            figures["curves"] = "curves.png"
        atomic_write_text(tmp / "controllers.json", bench.to_json())
        atomic_write_json(tmp / "timing.json", json.loads(json.dumps(bench.timing)))
        atomic_write_text(tmp / "report.md", report_md(bench, figures))
        return sorted(p.name for p in tmp.iterdir())
