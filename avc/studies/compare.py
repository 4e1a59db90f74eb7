"""``avc compare``: the four actuator concepts and the passive absorber, side by side.

For each active concept and mesh frequency the FxLMS loop runs on the concept's plant; the absorber
model runs at the same mesh frequencies; the frequency-domain study covers the whole band. The
result is a :class:`Comparison` (rows, plain-language verdicts, the band study); avc.report.compare
writes its report folder (JSON, CSV, Markdown with plots, and the scenario it ran). SI inside; Hz, dB,
mA only in the reported fields.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace

import numpy as np

from avc import checks
from avc.engine.rotor import check_scenario, parse_concepts
from avc.errors import InputError, InputTypeError
from avc.io import to_jsonable
from avc.scenario import Scenario
from avc.wording import level_change
from avc.threads import single_threaded
from plant.rotor import CONCEPTS, TORQUE_CONCEPTS

DEFAULT_MESH_HZ = (150.0, 300.0, 500.0, 800.0)
SHORT = {"c1_torque": "1 torque", "c1_force": "1 force", "c2": "2 coupling", "c3": "3 bearing",
         "c4": "4 shaft", "absorber": "absorber", "c3+c4": "3+4", "c1_force+c4": "1 force+4"}
PAIRS = ("c3+c4", "c1_force+c4")     # two actuators at once: one multichannel FxLMS on the housing sensor


@dataclass(frozen=True, eq=False)
class Comparison:
    """What :func:`run_compare` returns: the run's settings, one row per (concept, mesh frequency), the
    verdicts, the band study, the absorber study and the closed-loop results behind the active rows.
    ``pairs``: one row per (combination, mesh frequency), two actuators driven by one multichannel
    FxLMS (force_n and power_va the sums over the actuators, ``actuators`` the split, ``*_fd`` the
    frequency-domain minimum-norm forces beside); ``pair_verdicts``: does a pair beat the best single
    concept on force and on piezo power, by how much; ``pair_results`` their closed-loop results.
    The files and plots are made from it by :mod:`avc.report.compare`."""

    settings: dict
    rows: list
    verdicts: list
    band: object                      # avc.studies.frequency.ConceptStudy
    absorber: dict
    results: dict = field(default_factory=dict)   # (concept, mesh_hz) -> ClosedLoopResult
    pairs: list = field(default_factory=list)
    pair_results: dict = field(default_factory=dict)
    pair_verdicts: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """The JSON-ready summary (what summary.json holds): settings, rows, verdicts, the band's
        cross-point and the absorber study without its per-point list."""
        return to_jsonable({"settings": self.settings, "rows": self.rows, "verdicts": self.verdicts,
                            "pairs": self.pairs, "pair_verdicts": self.pair_verdicts,
                            "crosspoint_hz": self.band.crosspoint_hz,
                            "absorber": {k: v for k, v in self.absorber.items() if k != "points"}})

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False)


def check_settings(mesh_hz, duration_s, snr_err_db, seed=0, form="narrowband", pairs=PAIRS, progress=None) -> list:
    """The arguments of :func:`run_compare`, checked before any work; returns the mesh frequencies as
    floats. Messages name the parameter (the command line turns it into its flag)."""
    if isinstance(mesh_hz, (str, bytes)) or np.ndim(mesh_hz) != 1:
        raise InputTypeError(f"mesh_hz: expected a sequence of mesh frequencies [Hz], got {mesh_hz!r}",
                             parameter="mesh_hz")
    mesh = [checks.number(f, "mesh_hz", 0.0, lo_open=True, unit="Hz") for f in mesh_hz]
    if not mesh:
        raise InputError("mesh_hz: give at least one mesh frequency [Hz]", parameter="mesh_hz")
    checks.number(duration_s, "duration_s", 0.2, unit="s")
    checks.snr_db(snr_err_db, "snr_err_db")
    checks.seed(seed)
    checks.choice(form, "form", ("narrowband", "fir"))
    for p in checks.names(pairs, "pairs", "combinations such as c3+c4") if pairs else ():
        try:
            if len(parse_concepts(p)) < 2:
                raise InputError(f"a pair needs two or more concepts, got {p!r}")
        except InputError as exc:
            raise InputError(f"pairs: {exc}", parameter="pairs") from None
    checks.callback(progress)
    return mesh


ABSORBER_TARGETS = ("torsion", "mesh")
DEFAULT_ABSORBER_TARGET = "torsion"
AT_FLOOR_DB = 3.0     # "down to the noise floor" only within this of the predicted floor


def compare_mesh_hz(scn: Scenario, mesh_hz, target: str) -> list:
    """(mesh frequencies, tuning point): the fixed mesh frequencies plus the absorber's tuning point (if not
    already within 0.1 Hz of one), in ascending order."""
    mesh = [float(f) for f in mesh_hz]
    from avc.studies.absorber_rotor import tuning_point_hz

    checks.choice(target, "absorber_target", ABSORBER_TARGETS)
    f_t = tuning_point_hz(scn, target)   # where the absorber can work: the target mode of the rotor with its mass
    if f_t >= scn.time.fs_hz / 2:
        raise InputError(f"absorber_target: the {target} mode ({f_t:.0f} Hz) lies above fs/2 = "
                         f"{scn.time.fs_hz / 2:.0f} Hz, no mesh frequency can sit on it", parameter="absorber_target")
    if all(abs(f - f_t) > 0.1 for f in mesh):
        mesh.append(f_t)
    return sorted(mesh), f_t


@single_threaded
def run_compare(scn: Scenario, mesh_hz=DEFAULT_MESH_HZ, duration_s: float = 2.0, snr_err_db: float = 40.0,
                seed: int = 0, form: str = "narrowband", progress=None, absorber_target: str = DEFAULT_ABSORBER_TARGET,
                pairs=PAIRS) -> Comparison:
    """Run everything, one case after the other in this thread; ``progress(label)`` is called after each
    unit of work. The absorber is tuned to ``absorber_target`` (torsion: the gear-pair torsion mode; mesh:
    the mesh mode) and a mesh frequency on that mode joins ``mesh_hz`` (all concepts run there too).
    ``pairs``: the combinations run at every mesh frequency (default c3+c4 and c1_force+c4; () for none).
    Linear algebra runs on one BLAS thread unless ``AVC_BLAS_THREADS`` says otherwise
    (:func:`avc.threads.single_threaded`), so the numbers do not depend on the machine's core count."""
    from avc.studies.absorber_rotor import absorber_rotor_study
    from avc.studies.fxlms import fxlms_case

    check_scenario(scn)
    mesh_hz = check_settings(mesh_hz, duration_s, snr_err_db, seed, form, pairs, progress)
    mesh_hz, f_target = compare_mesh_hz(scn, mesh_hz, absorber_target)
    tick = progress or (lambda label: None)

    def run_case(c, f, **kw):     # one FxLMS run of a concept or a pair: (its JSON dict, its ClosedLoopResult)
        return fxlms_case(scn, c, f, duration_s=duration_s, snr_err_db=snr_err_db, seed=seed, form=form,
                          keep_result=True, **kw)

    active = _run_active(scn, mesh_hz, f_target, pairs, tick, run_case)
    ab = absorber_rotor_study(scn, absorber_target, mesh_hz, progress=lambda: tick("absorber"),
                              transient=False)   # (the report shows the steady lines only)
    settings = {"scenario": scn.name, "mesh_hz": mesh_hz, "duration_s": duration_s, "snr_err_db": snr_err_db,
                "snr_ref_db": math.inf, "seed": seed, "form": form, "model": "exact",
                "fs_hz": scn.time.fs_hz, "delay_samples": scn.time.delay_samples, "variant": scn.study.variant,
                "te_harmonics_m": list(scn.time.te_harmonics_m), "absorber_target": ab["target_mode"],
                "absorber_target_f_hz": ab["target_f_hz"], "absorber_point_hz": f_target,
                "fixed_mesh_hz": _fixed_mesh_hz(mesh_hz, f_target),
                "at_floor_db": AT_FLOOR_DB}
    return _with_absorber(settings, active, ab, f_target)


def _fixed_mesh_hz(mesh_hz, f_target) -> list:
    """The mesh frequencies asked for (without the absorber's tuning point), ascending."""
    return [float(f) for f in sorted(set(float(x) for x in mesh_hz) - {f_target})]


def _run_active(scn, mesh_hz, f_target, pairs, tick, run_case):
    """The frequency-domain study and the FxLMS runs of :func:`run_compare` (single concepts and pairs):
    (band, at_mesh, rows, results, prows, presults). ``run_case(concept, f, **kw)``: one FxLMS run."""
    from avc.studies.combine import combine_study
    from avc.studies.frequency import concept_study, study_on_grid

    band = concept_study(scn)
    at_mesh = study_on_grid(scn, mesh_hz, scn.study.variant)
    tick("frequency-domain study")
    rows, results = [], {}
    for c in CONCEPTS:
        for f in mesh_hz:
            js, r = run_case(c, f)
            results[(c, f)] = r
            rows.append(_active_row(c, f, js, float(at_mesh.force_n(c)[mesh_hz.index(f)])))
            rows[-1]["on_absorber_tuning"] = bool(abs(f - f_target) <= 0.1)
            tick(f"FxLMS {c} at {f:g} Hz")
    prows, presults = [], {}
    for pair in pairs:
        fd_min = combine_study(scn, pair, "force", f_hz=np.asarray(mesh_hz, dtype=float))
        fd_pow = (combine_study(scn, pair, "power", f_hz=np.asarray(mesh_hz, dtype=float))
                  if any(c in ("c3", "c4") for c in pair.split("+")) else None)
        for i, f in enumerate(mesh_hz):
            js, r = run_case(pair, f, loop_radius=False)   # (the table has no use for the loop's radius)
            presults[(pair, f)] = r
            prows.append(_pair_row(pair, f, js, fd_min, fd_pow, i))
            prows[-1]["single_fd"] = {"force_n": {c: float(at_mesh.force_n(c)[i]) for c in CONCEPTS},
                                      "power_va": {c: float(at_mesh.piezo[c].power_va[i]) for c in at_mesh.piezo}}
            prows[-1]["on_absorber_tuning"] = bool(abs(f - f_target) <= 0.1)
            tick(f"FxLMS {pair} at {f:g} Hz")
    return band, at_mesh, rows, results, prows, presults


def _with_absorber(settings, active, ab, f_target) -> Comparison:
    """The Comparison of the active runs and the absorber study: its rows and the verdicts. An absorber
    row's attenuation is against the rotor without it (its uncontrolled level, what fitting the absorber
    does, its mass included), and against the same mass locked (its dynamics alone) in
    ``attenuation_vs_locked_db``; both from the absorber's own model of the rotor."""
    band, at_mesh, rows, results, prows, presults = active
    for p in ab["points"]:
        rows.append({"concept": "absorber", "mesh_hz": p["mesh_hz"], "attenuation_db": p["attenuation_vs_no_mass_db"],
                     "attenuation_vs_locked_db": p["attenuation_vs_locked_db"],
                     "residual_db": p["housing_with_db"], "uncontrolled_db": p["housing_no_mass_db"],
                     "locked_db": p["housing_locked_db"],
                     "force_n": 0.0, "force_fd_n": 0.0, "voltage_v": None, "voltage_fd_v": None,
                     "current_ma": None, "power_va": 0.0, "converged_s": None, "within_limits": True,
                     "residual_floor_db": None, "above_floor_db": None, "at_floor": None, "converged": None,
                     "on_absorber_tuning": bool(abs(p["mesh_hz"] - f_target) <= 0.1),
                     "why": f"passive, no actuator; {level_change(p['attenuation_vs_no_mass_db'])} than the rotor "
                            f"without it; stroke {p['absorber_stroke_max_m'] * 1e6:.3g} um"})
    cmp = Comparison(settings=settings, rows=rows, verdicts=[], band=band, absorber=ab, results=results,
                     pairs=prows, pair_results=presults)
    return replace(cmp, verdicts=verdicts(cmp), pair_verdicts=pair_verdicts(cmp))


def _active_row(c, f, js, force_fd):
    why = js["verdict"]
    if js.get("piezo_verdict"):
        why += "; " + js["piezo_verdict"]
    elif c not in ("c3", "c4"):
        why += "; ideal actuator (no stack modelled)"
    if js["saturated"]:
        why += "; saturated"
    cur = js["current_a"][0] * 1e3 if js.get("current_a") else None
    fl = js["residual_floor_db"][0] if js.get("residual_floor_db") else None
    res = js["residual_db"][0]
    above = None if (fl is None or res is None) else res - fl
    return {"concept": c, "mesh_hz": f, "attenuation_db": js["attenuation_db"][0],
            "residual_floor_db": fl, "above_floor_db": above,
            "at_floor": None if above is None else bool(above <= AT_FLOOR_DB),
            "converged": js["converged_s"] is not None, "not_converged_why": js["not_converged_why"][0],
            "on_absorber_tuning": False,
            "residual_db": js["residual_db"][0], "uncontrolled_db": js["uncontrolled_db"][0],
            "force_n": js["force_n"][0], "force_fd_n": force_fd,
            "voltage_v": js["voltage_v"][0] if js.get("voltage_v") else None,
            "voltage_fd_v": js["voltage_fd_v"][0] if js.get("voltage_fd_v") else None,
            "current_ma": cur, "power_va": js["power_va"][0] if js.get("power_va") else None,
            "converged_s": js["converged_s"], "within_limits": bool(js["within_limits"]), "why": why}


def _state(r) -> str:
    """What an active row's line residual is, in words (never "noise floor" unless within AT_FLOOR_DB)."""
    if r["attenuation_db"] is None:
        return r["why"].split(";")[0]
    if r["at_floor"]:
        s = "at the sensor-noise floor"
        return s if r["converged"] else s + f" but not converged: {r['not_converged_why']}"
    if r["above_floor_db"] is not None:
        s = f"{r['above_floor_db']:.0f} dB above the predicted noise floor"
    else:
        s = "no sensor noise: numerical floor"
    if not r["converged"]:
        s += f", not converged: {r['not_converged_why']}"
    return s


def verdicts(cmp: Comparison) -> list:
    """Plain statements of which concept wins where, and why, from the numbers."""
    out = []
    rows = cmp.rows
    mesh = cmp.settings["mesh_hz"]
    active = [r for r in rows if r["concept"] != "absorber"]
    ok = [r for r in active if r["within_limits"] and r["converged"]]
    for f in mesh:
        here = [r for r in ok if r["mesh_hz"] == f]
        if not here:
            out.append(f"{f:.4g} Hz: no active concept converged within its limits")
            continue
        lo = min(here, key=lambda r: r["force_n"])
        stacks = [r for r in here if r["power_va"] is not None]
        best = max(here, key=lambda r: r["attenuation_db"])
        s = f"{f:.4g} Hz: lowest force {SHORT[lo['concept']]} ({lo['force_n']:.3g} N)"
        if stacks:
            pw = min(stacks, key=lambda r: r["power_va"])
            s += f", lowest piezo power {SHORT[pw['concept']]} ({pw['power_va']:.3g} VA)"
        s += f", best attenuation {SHORT[best['concept']]} ({best['attenuation_db']:.1f} dB)"
        off = [r for r in active if r["mesh_hz"] == f and r not in here]
        if off:
            s += "; not counted (not converged or outside its limits): " + ", ".join(
                f"{SHORT[r['concept']]} ({_state(r)})" for r in off)
        out.append(s)
    cp = cmp.band.crosspoint_hz
    if cp is not None:
        f3 = cmp.band.force_n("c3")
        f_peak = float(cmp.band.f_hz[int(np.argmax(f3))])
        out.append(f"concept 3 needs less force than concept 4 above {cp:.0f} Hz and more below it "
                   f"(frequency-domain cross-point, {cmp.band.variant}-coordinate variant); concept 3's force "
                   f"peaks at {f_peak:.0f} Hz ({f3.max():.3g} N), just above the shaft bending modes")
    F = {c: cmp.band.force_n(c) for c in CONCEPTS}
    small = np.minimum(F["c3"], F["c4"])
    for c in TORQUE_CONCEPTS:
        out.append(f"{SHORT[c]} needs a median {np.median(F[c] / small):.0f}x the force of the better of concepts "
                   f"3/4 over {cmp.band.f_hz[0]:g}-{cmp.band.f_hz[-1]:g} Hz (torque reported as T/R_g), and its "
                   "actuators rotate (slip rings)")
    med = float(np.median(20 * np.log10(F["c1_force"] / F["c4"])))
    out.append(f"concept 1 (force) and concept 4 need about the same force (median {med:+.1f} dB apart): "
               "both push the driven shaft near the gear")
    floor = [r for r in active if r["at_floor"]]
    rest = [r for r in active if not r["at_floor"]]
    snr = cmp.settings["snr_err_db"]
    if floor:
        a = [r["attenuation_db"] for r in floor]
        out.append(f"{len(floor)} of {len(active)} active runs cancel the mesh line down to the sensor-noise floor "
                   f"(residual within {AT_FLOOR_DB:g} dB of the predicted floor, or below it: {min(a):.0f}-{max(a):.0f} dB "
                   f"at {snr:g} dB sensor SNR); there the spread between concepts is the noise, not the concept; "
                   "force and power are what tell them apart")
    for r in rest:
        if r["attenuation_db"] is None:
            out.append(f"{SHORT[r['concept']]} at {r['mesh_hz']:.4g} Hz: {_state(r)}")
        else:
            out.append(f"{SHORT[r['concept']]} at {r['mesh_hz']:.4g} Hz: {r['attenuation_db']:.0f} dB in "
                       f"{cmp.settings['duration_s']:g} s, {_state(r)}")
    ab_rows = [r for r in rows if r["concept"] == "absorber"]
    if ab_rows:
        tuned = [r for r in ab_rows if r["on_absorber_tuning"]]
        forced = [r for r in ab_rows if not r["on_absorber_tuning"]]
        s = (f"the absorber, tuned to the {cmp.absorber['target_label']} at {cmp.absorber['target_f_hz']:.1f} Hz "
             "(the rotor with its mass)")
        if tuned:
            t = tuned[0]
            act_t = [r["attenuation_db"] for r in ok if r["mesh_hz"] == t["mesh_hz"]]
            s += (f": at a mesh frequency on that mode ({t['mesh_hz']:.1f} Hz, where it can work) the housing line "
                  f"is {level_change(t['attenuation_vs_locked_db'], 2)} through its dynamics (against the same mass "
                  f"locked) and {level_change(t['attenuation_db'])} against the rotor without it")
            if act_t:
                s += f", against {min(act_t):.0f}-{max(act_t):.0f} dB quieter for the converged active concepts there"
        if forced:
            dyn = max(abs(r["attenuation_vs_locked_db"]) for r in forced)
            net = ", ".join(f"{level_change(r['attenuation_db'])} at {r['mesh_hz']:g} Hz" for r in forced)
            s += (f"; on the forced lines away from its tuning its dynamics change the line by at most {dyn:.2g} dB, "
                  f"and its mass alone makes it {net} against the rotor without it")
        s += "; it needs no force or power"
        out.append(s)
    td = [r for r in ok if r["voltage_v"] and r["voltage_fd_v"]]
    if td:
        ratio = max(20 * np.log10(r["voltage_v"] / r["voltage_fd_v"]) for r in td)
        out.append(f"piezo voltage from the time histories is up to {ratio:.0f} dB above the paper's Eq. 16 figure: "
                   "the TE itself moves the actuator coordinate, which Eq. 16 leaves out")
    return out


def _pair_row(pair, f, js, fd_min, fd_pow, i):
    """One combination at one mesh frequency: the sums over its actuators (force_n = sum_j |F_j|, power_va
    = sum_j W_j of its stacks, from the time histories), the split, and the frequency-domain min-norm
    forces (``force_fd_n``, their stack power ``power_fd_va``) and least-power split (``power_min_fd_va``)."""
    ok = not js["diverged"]
    acts = []
    for j, a in enumerate(js["actuators"]):
        c = a["concept"]
        st = fd_min.stacks.get(c)
        acts.append({"concept": c, "force_n": a["force_n"][0] if ok else None,
                     "force_fd_n": float(abs(fd_min.force_n[i, j])),
                     "voltage_v": a["voltage_v"][0] if a["voltage_v"] else None,
                     "current_ma": a["current_a"][0] * 1e3 if a["current_a"] else None,
                     "power_va": a["power_va"][0] if a["power_va"] else None,
                     "power_fd_va": float(st["power_va"][i]) if st is not None else None})
    has_stack = bool(fd_min.stacks)
    fl = js["residual_floor_db"][0] if js.get("residual_floor_db") else None
    res = js["residual_db"][0]
    above = None if (fl is None or res is None) else res - fl
    why = js["verdict"]
    if js["saturated"]:
        why += "; saturated"
    if any(c not in ("c3", "c4") for c in pair.split("+")):
        why += "; " + ", ".join(c for c in pair.split("+") if c not in ("c3", "c4")) + " ideal (no stack modelled)"
    return {"concept": pair, "mesh_hz": f, "attenuation_db": js["attenuation_db"][0],
            "residual_floor_db": fl, "above_floor_db": above,
            "at_floor": None if above is None else bool(above <= AT_FLOOR_DB),
            "converged": js["converged_s"] is not None, "not_converged_why": js["not_converged_why"][0],
            "on_absorber_tuning": False, "residual_db": res, "uncontrolled_db": js["uncontrolled_db"][0],
            "force_n": js["totals"]["force_n"][0] if ok else None, "force_fd_n": float(fd_min.sum_force_n[i]),
            "voltage_v": None, "voltage_fd_v": None, "current_ma": None,
            "power_va": js["totals"]["power_va"][0] if ok and has_stack else None,
            "power_fd_va": float(fd_min.sum_power_va[i]) if has_stack else None,
            "power_min_fd_va": float(fd_pow.sum_power_va[i]) if fd_pow is not None else None,
            "converged_s": js["converged_s"], "within_limits": bool(js["within_limits"]), "why": why,
            "actuators": acts}


def _db(x, ref, power=False):
    return (10 if power else 20) * math.log10(x / ref)


def pair_verdicts(cmp: Comparison) -> list:
    """Per combination and mesh frequency: does it beat the best single concept on force (sum_j |F_j|
    against the least single force) and on piezo power (sum_j W_j against the least single stack power),
    by how much (dB, negative = the pair needs less), from the time-domain runs, with the frequency-
    domain figures beside (min-norm forces; the least-power split)."""
    out = []
    singles = [r for r in cmp.rows if r["concept"] != "absorber" and r["within_limits"] and r["converged"]]
    for p in cmp.pairs:
        f = p["mesh_hz"]
        name = f"{SHORT[p['concept']]} pair at {f:.4g} Hz"
        if p["force_n"] is None:
            out.append(f"{name}: not counted ({_state(p)})")
            continue
        here = [r for r in singles if r["mesh_hz"] == f]
        if not here:
            out.append(f"{name}: no single concept converged within its limits to compare with")
            continue
        counted = p["converged"] and p["within_limits"]
        lo = min(here, key=lambda r: r["force_n"])
        d = _db(p["force_n"], lo["force_n"])
        d_fd = _db(p["force_fd_n"], lo["force_fd_n"])
        split = ", ".join(f"{SHORT[a['concept']]} {a['force_n']:.3g} N" for a in p["actuators"])
        s = (f"{name}: force sum {p['force_n']:.3g} N ({split}), {d:+.1f} dB against the best single concept "
             f"{SHORT[lo['concept']]} ({lo['force_n']:.3g} N): {'beats it' if d < -0.01 else 'does not beat it'} "
             f"(frequency domain, min-norm: {p['force_fd_n']:.3g} N, {d_fd:+.1f} dB)")
        stacks = [r for r in here if r["power_va"] is not None]
        if p["power_va"] is not None and stacks:
            pw = min(stacks, key=lambda r: r["power_va"])
            dp = _db(p["power_va"], pw["power_va"], power=True)
            s += (f"; piezo power {p['power_va']:.3g} VA, {dp:+.1f} dB against the best single stack "
                  f"{SHORT[pw['concept']]} ({pw['power_va']:.3g} VA): {'beats it' if dp < -0.01 else 'does not beat it'}")
            fd_alone = p.get("single_fd", {}).get("power_va", {}).get(pw["concept"])
            if fd_alone is not None and p["power_fd_va"] is not None:
                s += (f" (frequency domain, Eq. 19 against {fd_alone:.3g} VA: min-norm split {p['power_fd_va']:.3g} VA, "
                      f"{_db(p['power_fd_va'], fd_alone, True):+.1f} dB")
                if p["power_min_fd_va"] is not None:
                    s += (f"; least-power split {p['power_min_fd_va']:.3g} VA, "
                          f"{_db(p['power_min_fd_va'], fd_alone, True):+.1f} dB")
                s += ")"
            ideal = [c for c in p["concept"].split("+") if c not in ("c3", "c4")]
            if ideal:
                s += f"; {', '.join(SHORT[c] for c in ideal)} has no stack model: its power is not counted"
        if not counted:
            s += f"; not counted ({_state(p)}{'' if p['within_limits'] else '; outside its limits'})"
        out.append(s)
    if cmp.pairs:
        out.append("with one housing sensor a pair can never need a smaller force sum than the best single concept "
                   "(|y| <= sum_j |H_j||F_j| <= max_j |H_j| sum_j |F_j|); the time-domain loop without leakage "
                   "converges to the minimum-norm split, not the least-power one (leakage per actuator, "
                   "--leak a,b, moves it there)")
    return out
