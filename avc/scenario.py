"""Scenarios: a TOML file validated into frozen dataclasses.

Precedence (one rule everywhere): ``--set KEY=VALUE`` > scenario file > built-in baseline.
The built-in baseline is ``avc/scenarios/baseline.toml``; it equals the dataclass defaults
(a test keeps them in step). Keys are ``section.name``; ``avc modes --list-keys`` lists them.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path

from avc.errors import ScenarioError
from plant.piezo import PiezoParams
from plant.rotor import RotorParams


@dataclass(frozen=True)
class ExcitationParams:
    """Transmission error of the frequency-domain study (Eq. 9): amplitude in m."""

    te_amplitude_m: float = 10e-6


@dataclass(frozen=True)
class StudyParams:
    """Frequency band of the concept study (Hz at the edge) and the actuation variant."""

    f_min_hz: float = 100.0
    f_max_hz: float = 1000.0
    points: int = 901
    variant: str = "single"


@dataclass(frozen=True)
class TimeParams:
    """Time-domain settings (gear_rotor.md §9)."""

    fs_hz: float = 20000.0
    pinion_teeth: int = 27
    gear_teeth: int = 27
    te_harmonics_m: tuple = (10e-6,)       # e_h, h = 1, 2, ...
    te_phases_deg: tuple = (0.0,)          # phi_h
    delay_samples: int = 1                 # computational delay in the loop
    truncate_above_hz: float = 0.0         # drop modes above this (static correction kept); 0 = keep all


@dataclass(frozen=True)
class AbsorberOnRotorParams:
    """The internal-resonance absorber mounted on the driven gear (gear_rotor.md §9)."""

    mass_kg: float = 0.020
    radius_m: float = 0.030
    damping_ratio: float = 0.007
    target_mode: str = "mesh"


@dataclass(frozen=True)
class Scenario:
    rotor: RotorParams = field(default_factory=RotorParams)
    piezo: PiezoParams = field(default_factory=PiezoParams)
    excitation: ExcitationParams = field(default_factory=ExcitationParams)
    study: StudyParams = field(default_factory=StudyParams)
    time: TimeParams = field(default_factory=TimeParams)
    absorber_on_rotor: AbsorberOnRotorParams = field(default_factory=AbsorberOnRotorParams)
    name: str = "baseline"


SECTIONS = {
    "rotor": RotorParams, "piezo": PiezoParams, "excitation": ExcitationParams,
    "study": StudyParams, "time": TimeParams, "absorber_on_rotor": AbsorberOnRotorParams,
}

# constraints: (lower, upper, lower_open, upper_open) for numbers; a tuple of strings for choices
_POS = (0.0, math.inf, True, True)
_NONNEG = (0.0, math.inf, False, True)
CONSTRAINTS = {
    "rotor.modal_damping": (0.0, 1.0, False, True),
    "rotor.bearing_tilt_k_nm_per_rad": _NONNEG,
    "rotor.torque_transducer_inertia_kg_m2": _NONNEG,
    "rotor.gear_position_fraction": (0.0, 1.0, True, True),
    "rotor.polar_inertia_factor": (0.0, 1.0, True, False),
    "rotor.c4_side": ("in", "out"),
    "rotor.conn_lateral": ("clamped", "free"),
    "rotor.element_refinement": (1, 64, False, False),
    "piezo.coupling_k2": (0.0, 1.0, False, True),
    "study.points": (2, 200001, False, False),
    "study.variant": ("single", "reaction"),
    "time.pinion_teeth": (1, 10000, False, False),
    "time.gear_teeth": (1, 10000, False, False),
    "time.delay_samples": (0, 1000, False, False),
    "time.truncate_above_hz": _NONNEG,
    "absorber_on_rotor.mass_kg": _NONNEG,
    "absorber_on_rotor.damping_ratio": _NONNEG,
    "absorber_on_rotor.target_mode": ("mesh", "torsion"),
    "excitation.te_amplitude_m": _NONNEG,
    "study.f_min_hz": _POS,
}


def all_keys() -> list:
    return [f"{s}.{f.name}" for s, cls in SECTIONS.items() for f in fields(cls)]


def _check_number(key, value, kind):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key}: expected a number, got {value!r}")
    if kind is int and not (isinstance(value, int) or float(value).is_integer()):
        raise ScenarioError(f"{key}: expected a whole number, got {value!r}")
    v = int(value) if kind is int else float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"{key}: must be finite, got {value!r}")
    lo, hi, lo_open, hi_open = CONSTRAINTS.get(key, _POS)
    bad = (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi)
    if bad:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ScenarioError(f"{key}: {value!r} is out of range; allowed {lb}{lo:g}, {hi:g}{rb}")
    return v


def _coerce(key, value, default):
    """Validate one value against the type of its default and its constraint."""
    if isinstance(default, str):
        choices = CONSTRAINTS.get(key)
        if not isinstance(value, str):
            raise ScenarioError(f"{key}: expected a string, got {value!r}")
        if choices and value not in choices:
            raise ScenarioError(f"{key}: {value!r} is not allowed; allowed: {', '.join(choices)}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or len(value) == 0:
            raise ScenarioError(f"{key}: expected a non-empty list of numbers, got {value!r}")
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise ScenarioError(f"{key}: every entry must be a finite number, got {v!r}")
            if key == "time.te_harmonics_m" and v < 0:
                raise ScenarioError(f"{key}: amplitudes must be >= 0, got {v!r}")
            out.append(float(v))
        return tuple(out)
    return _check_number(key, value, int if isinstance(default, int) else float)


def _apply(scn: Scenario, table: dict, origin: str) -> Scenario:
    changes = {}
    for section, values in table.items():
        if section == "name":
            if not isinstance(values, str):
                raise ScenarioError(f"name: expected a string, got {values!r}")
            changes["name"] = values
            continue
        if section not in SECTIONS:
            raise ScenarioError(f"{origin}: unknown section [{section}]; allowed: {', '.join(SECTIONS)}")
        if not isinstance(values, dict):
            raise ScenarioError(f"{origin}: [{section}] must be a table")
        current = getattr(scn, section)
        names = {f.name for f in fields(current)}
        upd = {}
        for k, v in values.items():
            key = f"{section}.{k}"
            if k not in names:
                raise ScenarioError(f"{origin}: unknown key {key!r}; allowed in [{section}]: {', '.join(sorted(names))}")
            upd[k] = _coerce(key, v, getattr(current, k))
        changes[section] = replace(current, **upd)
    return replace(scn, **changes)


def _cross_checks(scn: Scenario) -> None:
    st = scn.study
    if not st.f_max_hz > st.f_min_hz:
        raise ScenarioError(f"study: empty band, f_max_hz={st.f_max_hz:g} must exceed f_min_hz={st.f_min_hz:g}")
    r = scn.rotor
    for name in ("driven_shaft_length_m", "driving_shaft_length_m"):
        if not r.outboard_bearing_offset_m < getattr(r, name):
            raise ScenarioError(f"rotor.outboard_bearing_offset_m must be smaller than rotor.{name}")
    if len(scn.time.te_phases_deg) != len(scn.time.te_harmonics_m):
        raise ScenarioError("time.te_phases_deg must have one entry per time.te_harmonics_m entry")


def parse_override(text: str) -> tuple[str, str, object]:
    """``section.key=value`` -> (section, key, value); the value is read as TOML, else as a string."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. rotor.bearing_k_n_per_m=4e7")
    key, raw = text.split("=", 1)
    key = key.strip()
    if key.count(".") != 1:
        raise ScenarioError(f"--set {key!r}: expected section.name; known keys: avc modes --list-keys")
    section, name = key.split(".")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    if isinstance(value, float) and math.isnan(value):
        raise ScenarioError(f"{key}: must be finite, got nan")
    return section, name, value


def builtin_path(name: str = "baseline") -> Path:
    return Path(str(resources.files("avc.scenarios").joinpath(f"{name}.toml")))


def read_toml(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"--scenario: file not found: {path}")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"--scenario {path}: not valid TOML ({exc})") from None


def load_scenario(path=None, overrides=()) -> Scenario:
    """Built-in baseline, then the file at ``path`` (if any), then each ``section.key=value``."""
    scn = _apply(Scenario(), read_toml(builtin_path()), "baseline.toml")
    if path is not None:
        scn = _apply(scn, read_toml(path), str(path))
    for text in overrides:
        section, name, value = parse_override(text)
        scn = _apply(scn, {section: {name: value}}, "--set")
    _cross_checks(scn)
    return scn


def to_toml(scn: Scenario) -> str:
    """Write a scenario back as TOML (every value explicit), so a run can be repeated."""
    lines = [f'name = "{scn.name}"', ""]
    for section in SECTIONS:
        lines.append(f"[{section}]")
        obj = getattr(scn, section)
        for f in fields(obj):
            lines.append(f"{f.name} = {_toml_value(getattr(obj, f.name))}")
        lines.append("")
    return "\n".join(lines)


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)
