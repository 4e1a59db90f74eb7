"""One case = one concept at one operating point; the unit of work of ``avc sweep`` and ``avc compare``.

A case is a plain dict (JSON/TOML friendly):
    {"kind": "frequency", "concept": "c3", "mesh_hz": 300.0, "variant": "single",
     "rotor.shaft_radius_m": 6.35e-3, ...}
Keys with a dot are scenario overrides (section.name). ``run_case`` returns a flat dict of metrics
(numbers, strings, bools or None; never NaN). Bad values raise ``avc.errors.AvcError``.
"""
from __future__ import annotations

import math

import numpy as np

from avc.errors import InputError
from avc.scenario import Scenario, load_scenario
from avc.studies.ranges import RUN_NUMBERS
from plant.rotor import CONCEPTS

CASE_KINDS = ("frequency", "fxlms", "absorber")
_COMMON = ("kind", "concept", "mesh_hz", "variant")
# the plain (non-dotted) keys each kind reads; load_spec of avc.sweep rejects any other
CASE_KEYS = {
    "frequency": _COMMON,
    "fxlms": _COMMON + ("harmonics", "duration_s", "form", "taps", "mu", "mu_fraction", "normalized", "leak", "model",
                        "model_phase_error_deg", "snr_ref_db", "snr_err_db", "seed"),
    "absorber": ("kind", "concept", "mesh_hz", "target_mode"),
}
# per-harmonic metrics reported as the fundamental's value (and the whole list as KEY_h)
PER_HARMONIC = ("attenuation_db", "residual_db", "uncontrolled_db", "force_n", "voltage_v", "current_a",
                "power_va", "voltage_fd_v", "td_vs_fd_db")


def _choice(choices):
    def check(key, v):
        if not isinstance(v, str) or v not in choices:
            raise InputError(f"{key}: {v!r} is not allowed; allowed: {', '.join(choices)}", parameter=key)
        return v
    return check


def _boolean(key, v):
    if not isinstance(v, bool):
        raise InputError(f"{key}: expected true or false, got {v!r}", parameter=key)
    return v


def _value_checks(kind: str) -> dict:
    """Checker per plain case key of ``kind``; every key of CASE_KEYS[kind] but "kind" has one."""
    from controllers.fxlms import FORMS
    from plant.rotor import VARIANTS
    from avc.studies.fxlms import MODEL_KINDS

    if kind == "absorber":
        return {"concept": _choice(("absorber",)), "mesh_hz": RUN_NUMBERS["mesh_hz"],
                "target_mode": _choice(("mesh", "torsion"))}
    checks = {"concept": _choice(tuple(CONCEPTS)), "mesh_hz": RUN_NUMBERS["mesh_hz"], "variant": _choice(VARIANTS)}
    if kind == "fxlms":
        checks.update(RUN_NUMBERS, form=_choice(FORMS), normalized=_boolean, model=_choice(MODEL_KINDS))
    return checks


def check_case_value(kind: str, key: str, value):
    """``value`` of the plain case key ``key`` of a ``kind`` case, checked before any case runs (the
    ranges of scenario keys section.name are in avc.schema); InputError naming key, value and range.
    Allowed: concept one of the concepts (an absorber case: "absorber"); mesh_hz in [1, 5e4] Hz;
    fxlms: duration_s in (0, 3600] s, harmonics 1..64, taps 1..4096, mu in (0, 1e30], mu_fraction in
    [1e-6, 1), leak in [0, 1e30], model_phase_error_deg in [-180, 180], snr_*_db in [-60, 300] dB or inf (no noise),
    seed 0..2^32-1, form/model/variant one of their names, normalized true or false."""
    checks = _value_checks(kind)
    if key not in checks:
        raise InputError(f"{key}: not a key of a {kind!r} case; allowed: {', '.join(CASE_KEYS[kind][1:])} "
                         "or a scenario key section.name", parameter=key)
    return checks[key](key, value)


def scenario_for(case: dict, scenario_path=None) -> Scenario:
    """The scenario of a case: the file (or built-in baseline) plus the case's dotted keys."""
    overrides = [f"{k}={_toml_literal(v)}" for k, v in case.items() if "." in k]
    return load_scenario(scenario_path, overrides)


def _toml_literal(v):
    if isinstance(v, str):
        return '"' + v + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_literal(x) for x in v) + "]"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


def _number(case: dict, key: str, default):
    v = case.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{key}: expected a number, got {v!r}", parameter=key)
    return float(v)


def _frequency_case(case: dict, scn: Scenario) -> dict:
    from avc.studies.frequency import study_on_grid

    concept = case.get("concept")
    if concept not in CONCEPTS:
        raise InputError(f"concept: unknown concept {concept!r}; allowed: {', '.join(CONCEPTS)}", parameter="concept")
    mesh_hz = _number(case, "mesh_hz", 300.0)
    if not math.isfinite(mesh_hz) or mesh_hz <= 0:
        raise InputError(f"mesh_hz: must be a finite frequency > 0 Hz, got {case.get('mesh_hz')!r}",
                         parameter="mesh_hz")
    variant = case.get("variant", scn.study.variant)
    st = study_on_grid(scn, [mesh_hz], variant, (concept,))
    acc = st.housing_accel_te["c2" if concept == "c2" else "baseline"][0]
    out = {
        "uncontrolled_db": float(20 * np.log10(abs(acc))),
        "force_n": float(st.force_n(concept)[0]),
        "si_db": float(st.si_db(concept)[0]),
        "voltage_v": None, "current_a": None, "power_va": None,
    }
    if concept in st.piezo:
        p = st.piezo[concept]
        out.update(voltage_v=float(abs(p.voltage_v[0])), current_a=float(abs(p.current_a[0])),
                   power_va=float(p.power_va[0]), stroke_m=float(p.stroke_m[0]))
        out["within_limits"] = bool(out["voltage_v"] <= scn.piezo.v_max_v and out["stroke_m"] <= scn.piezo.stroke_m)
    return out


def _fxlms_case(case: dict, scn: Scenario) -> dict:
    from avc.studies.fxlms import fxlms_case

    concept = case.get("concept")
    if concept not in CONCEPTS:
        raise InputError(f"concept: unknown concept {concept!r}; allowed: {', '.join(CONCEPTS)}", parameter="concept")
    kw = {}
    if case.get("mu") is not None and case.get("mu_fraction") is not None:
        raise InputError("mu_fraction: give mu (absolute step) or mu_fraction (of the computed bound), not both",
                         parameter="mu_fraction")
    for key in ("mesh_hz", "duration_s", "mu", "mu_fraction", "leak", "model_phase_error_deg", "snr_ref_db",
                "snr_err_db"):
        if key in case and case[key] is not None:
            kw[key] = _number(case, key, None)
    for key in ("harmonics", "taps", "seed"):
        if key in case:
            v = case[key]
            if isinstance(v, bool) or not isinstance(v, int):
                raise InputError(f"{key}: expected a whole number, got {v!r}", parameter=key)
            kw[key] = v
    for key in ("form", "model", "variant"):
        if key in case:
            kw[key] = str(case[key])
    if "normalized" in case:
        kw["normalized"] = bool(case["normalized"])
    out = fxlms_case(scn, concept, **kw)
    for key in PER_HARMONIC:
        v = out.get(key)
        if isinstance(v, list):
            if len(v) > 1:
                out[f"{key}_h"] = v
            out[key] = v[0] if v else None
    for key in ("concept", "mesh_hz"):
        out.pop(key, None)
    return out


def _absorber_case(case: dict, scn: Scenario) -> dict:
    from avc.studies.absorber_rotor import absorber_rotor_study

    mesh_hz = _number(case, "mesh_hz", 300.0)
    res = absorber_rotor_study(scn, case.get("target_mode"), [mesh_hz], transient=False)
    p = res["points"][0]
    return {
        "uncontrolled_db": p["housing_no_mass_db"], "residual_db": p["housing_with_db"],
        "attenuation_db": p["attenuation_vs_no_mass_db"], "locked_db": p["housing_locked_db"],
        "attenuation_vs_locked_db": p["attenuation_vs_locked_db"], "force_n": 0.0, "voltage_v": None, "current_a": None,
        "power_va": 0.0, "converged_s": None, "diverged": False, "within_limits": True,
        "absorber_stroke_max_m": p["absorber_stroke_max_m"], "target_f_hz": res["target_f_hz"],
        "verdict": "passive: no actuator force or power",
    }


def run_case(case: dict, scenario_path=None) -> dict:
    """Run one case; returns the case's own keys plus its metrics (fxlms per-harmonic lists are reported
    as the fundamental's value, with the whole list as ``KEY_h`` when there are several harmonics)."""
    kind = case.get("kind", "frequency")
    if kind not in CASE_KINDS:
        raise InputError(f"kind: unknown case kind {kind!r}; allowed: {', '.join(CASE_KINDS)}", parameter="kind")
    unknown = [k for k in case if "." not in k and k not in CASE_KEYS[kind]]
    if unknown:
        raise InputError(f"{unknown[0]}: not a key of a {kind!r} case; allowed: {', '.join(CASE_KEYS[kind])} "
                         "or a scenario key section.name")
    scn = scenario_for(case, scenario_path=scenario_path)
    if kind == "frequency":
        metrics = _frequency_case(case, scn)
    elif kind == "fxlms":
        metrics = _fxlms_case(case, scn)
    else:
        if case.get("concept", "absorber") != "absorber":
            raise InputError("concept: an 'absorber' case has concept 'absorber' (or none)", parameter="concept")
        metrics = _absorber_case(case, scn)
    return {**case, "kind": kind, **metrics}
