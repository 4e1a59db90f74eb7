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
from plant.rotor import CONCEPTS

CASE_KINDS = ("frequency",)


def scenario_for(case: dict, base: Scenario | None = None, scenario_path=None) -> Scenario:
    """The scenario of a case: the file (or built-in baseline) plus the case's dotted keys."""
    overrides = [f"{k}={_toml_literal(v)}" for k, v in case.items() if "." in k]
    if base is not None and not overrides:
        return base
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
        raise InputError(f"{key}: expected a number, got {v!r}")
    return float(v)


def _frequency_case(case: dict, scn: Scenario) -> dict:
    from avc.frequency import study_on_grid

    concept = case.get("concept")
    if concept not in CONCEPTS:
        raise InputError(f"concept: unknown concept {concept!r}; allowed: {', '.join(CONCEPTS)}")
    mesh_hz = _number(case, "mesh_hz", 300.0)
    if not math.isfinite(mesh_hz) or mesh_hz <= 0:
        raise InputError(f"mesh_hz: must be a finite frequency > 0 Hz, got {case.get('mesh_hz')!r}")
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


def run_case(case: dict, scenario_path=None) -> dict:
    """Run one case; returns the case's own keys plus its metrics."""
    kind = case.get("kind", "frequency")
    if kind not in CASE_KINDS:
        raise InputError(f"kind: unknown case kind {kind!r}; allowed: {', '.join(CASE_KINDS)}")
    scn = scenario_for(case, scenario_path=scenario_path)
    metrics = _frequency_case(case, scn)
    return {**case, "kind": kind, **metrics}
