"""Scenarios: a TOML file validated against one schema type into frozen values.

Two scenario kinds share everything here: the geared rotor (built-in ``avc/scenarios/baseline.toml``,
validated into the frozen dataclasses below; :func:`load_scenario`) and the internal-resonance
absorber of Jin et al. 2022 (built-in ``avc/scenarios/jin2022.toml``; :func:`load_absorber_scenario`).

* One schema type, in :mod:`avc.schema` (re-exported here): every key is a :class:`Key` (kind,
  closed/open bounds, choices, unit, whether inf is allowed, a one-line description);
  ``ROTOR_SCHEMA`` and ``ABSORBER_SCHEMA`` map section -> name -> Key. Every physical key has a
  plausible range for a single-stage gear transmission test rig; a value outside it is a
  ScenarioError naming the key, the value and the range (one line).
* One precedence rule: ``--set SECTION.NAME=VALUE`` > scenario file > built-in file.
* One ``--set`` parser (:func:`parse_override`) and one TOML reader (:func:`read_toml`).

Keys are ``section.name``; ``avc modes --list-keys`` lists the rotor's with unit and range. SI units.
"""
from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from avc.errors import InputTypeError, ScenarioError
from avc.schema import (ABSORBER_SCHEMA, KINDS, ROTOR_SCHEMA, Key, all_keys,  # noqa: F401 - re-exported
                        schema_key)
from plant.housing import HousingParams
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
    """Time-domain settings (docs/rotor.rst)."""

    fs_hz: float = 20000.0
    pinion_teeth: int = 27
    gear_teeth: int = 27
    te_harmonics_m: tuple = (10e-6,)       # e_h, h = 1, 2, ...
    te_phases_deg: tuple = (0.0,)          # phi_h
    delay_samples: int = 1                 # computational delay in the loop
    truncate_above_hz: float = 0.0         # drop modes above this (static correction kept); 0 = keep all


@dataclass(frozen=True)
class AbsorberOnRotorParams:
    """The internal-resonance absorber mounted on the driven gear (docs/rotor.rst)."""

    mass_kg: float = 0.020
    radius_m: float = 0.030
    damping_ratio: float = 0.007
    target_mode: str = "torsion"


@dataclass(frozen=True)
class Scenario:
    rotor: RotorParams = field(default_factory=RotorParams)
    piezo: PiezoParams = field(default_factory=PiezoParams)
    excitation: ExcitationParams = field(default_factory=ExcitationParams)
    study: StudyParams = field(default_factory=StudyParams)
    time: TimeParams = field(default_factory=TimeParams)
    absorber_on_rotor: AbsorberOnRotorParams = field(default_factory=AbsorberOnRotorParams)
    name: str = "baseline"

    @property
    def housing(self) -> HousingParams:
        """Section [housing]: carried by the rotor (``rotor.housing``), where every model builder sees it."""
        return self.rotor.housing


SECTIONS = {
    "rotor": RotorParams, "housing": HousingParams, "piezo": PiezoParams, "excitation": ExcitationParams,
    "study": StudyParams, "time": TimeParams, "absorber_on_rotor": AbsorberOnRotorParams,
}


def key_table(values: dict, schema=None) -> list:
    """One JSON-ready dict per key: key, value, kind, unit, range (text), lower, upper, lower_open,
    upper_open, off, choices, description. ``values`` maps section -> name -> value (or is a
    :class:`Scenario`). Infinite bounds are given as None."""
    schema = ROTOR_SCHEMA if schema is None else schema
    rows = []
    for s, sec in schema.items():
        for k, spec in sec.items():
            v = getattr(getattr(values, s), k) if isinstance(values, Scenario) else values[s][k]
            row = {"key": f"{s}.{k}", "value": list(v) if isinstance(v, tuple) else v, "kind": spec.kind,
                   "unit": spec.unit, "range": spec.range_text(), "description": spec.description}
            if spec.numeric:
                row.update(lower=spec.lower if math.isfinite(spec.lower) else None,
                           upper=spec.upper if math.isfinite(spec.upper) else None,
                           lower_open=spec.lower_open, upper_open=spec.upper_open, off=spec.off)
            if spec.choices:
                row["choices"] = list(spec.choices)
            rows.append(row)
    return rows


# ------------------------------------------------------------------------------------------------
# shared reading: TOML file, --set, precedence
# ------------------------------------------------------------------------------------------------
def _apply(schema: dict, values: dict, table: dict, origin: str, parameter: str | None = None) -> None:
    """Validate ``table`` (section -> name -> value, plus an optional top-level ``name``) against
    ``schema`` into ``values`` in place; ``origin`` is where the table comes from, ``parameter`` the
    argument of :func:`load_scenario` that gave it (an unknown key is reported on it)."""
    for section, sub in table.items():
        if section == "name":
            if not isinstance(sub, str):
                raise ScenarioError(f"name: expected a string, got {sub!r}", parameter="name")
            values["name"] = sub
            continue
        if section not in schema:
            raise ScenarioError(f"{origin}: unknown section [{section}]; allowed: {', '.join(schema)}",
                                parameter=parameter)
        if not isinstance(sub, dict):
            raise ScenarioError(f"{origin}: [{section}] must be a table", parameter=parameter)
        for name, val in sub.items():
            key = f"{section}.{name}"
            if name not in schema[section]:
                raise ScenarioError(f"{origin}: unknown key {key!r}; allowed in [{section}]: "
                                    f"{', '.join(sorted(schema[section]))}", parameter=parameter)
            values[section][name] = schema[section][name].check(key, val)


def _load_values(schema: dict, builtin: Path, path, overrides) -> dict:
    """Built-in file (must hold every key), then the file ``path`` (if any), then each of ``overrides``."""
    values: dict = {s: {} for s in schema}
    _apply(schema, values, read_toml(builtin), f"built-in {builtin.name}")
    missing = [k for k in all_keys(schema) if k.split(".")[1] not in values[k.split(".")[0]]]
    if missing:
        raise ScenarioError(f"built-in {builtin.name} lacks {', '.join(missing)}")
    if path is not None:
        _apply(schema, values, read_toml(path), str(path), "path")
    for text in overrides or ():
        section, name, value = parse_override(text)
        _apply(schema, values, {section: {name: value}}, "overrides", "overrides")
    return values


def parse_override(text: str) -> tuple[str, str, object]:
    """``section.key=value`` -> (section, key, value); the value is read as TOML, else as a string."""
    if "=" not in text:
        raise ScenarioError(f"overrides: {text!r}: expected KEY=VALUE, e.g. rotor.bearing_k_n_per_m=4e7",
                            parameter="overrides")
    key, raw = text.split("=", 1)
    key = key.strip()
    if key.count(".") != 1:
        raise ScenarioError(f"overrides: {key!r}: expected section.name; known keys: avc modes --list-keys",
                            parameter="overrides")
    section, name = key.split(".")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    except RecursionError:          # tomllib recurses per nesting level
        raise ScenarioError(f"--set {key}: the value is nested too deeply to read; a scenario value is a "
                            "number, a string or a flat list") from None
    if isinstance(value, float) and math.isnan(value):
        raise ScenarioError(f"{key}: must be finite, got nan", parameter=key)
    return section, name, value


def builtin_path(name: str = "baseline") -> Path:
    return Path(str(resources.files("avc.scenarios").joinpath(f"{name}.toml")))


def read_toml(path) -> dict:
    """A scenario file as a dict; a missing file, a directory, an unreadable or non-UTF-8 file, a
    TOML syntax error and nesting deeper than the parser's recursion are each a one-line
    ScenarioError naming the file."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"path: {path}: is a directory, expected a TOML file", parameter="path")
    if not path.is_file():
        raise ScenarioError(f"path: file not found: {path}", parameter="path")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"path: {path}: not UTF-8 text (byte {exc.start}: "
                            f"{exc.object[exc.start:exc.start + 1]!r}); TOML files are UTF-8",
                            parameter="path") from None
    except tomllib.TOMLDecodeError as exc:
        msg = " ".join(str(exc).split())
        raise ScenarioError(f"path: {path}: not valid TOML ({msg})", parameter="path") from None
    except RecursionError:          # tomllib recurses per level of nested arrays or inline tables
        raise ScenarioError(f"path: {path}: nested too deeply to read (arrays or inline tables hundreds "
                            "of levels deep); a scenario holds numbers, strings and flat lists",
                            parameter="path") from None
    except OSError as exc:
        raise ScenarioError(f"path: {path}: cannot read ({exc.strerror})", parameter="path") from None


# ------------------------------------------------------------------------------------------------
# the rotor scenario
# ------------------------------------------------------------------------------------------------
def _check_sources(path, overrides):
    """``path``: None or a file path; ``overrides``: a sequence of "KEY=VALUE" str (a lone str is refused:
    it would be read one character at a time)."""
    if path is not None and not isinstance(path, (str, os.PathLike)):
        raise InputTypeError(f"path: expected a file path (str or os.PathLike) or None, got {type(path).__name__}",
                             parameter="path")
    if overrides is None:
        return path, ()
    if isinstance(overrides, (str, bytes)):
        raise InputTypeError(f"overrides: expected a sequence of 'section.key=value' str, got the str {overrides!r}; "
                             "wrap it in a list", parameter="overrides")
    try:
        ov = tuple(overrides)
    except TypeError:
        raise InputTypeError(f"overrides: expected a sequence of 'section.key=value' str, got "
                             f"{type(overrides).__name__}", parameter="overrides") from None
    bad = [o for o in ov if not isinstance(o, str)]
    if bad:
        raise InputTypeError(f"overrides: every entry must be a 'section.key=value' str, got {bad[0]!r}",
                             parameter="overrides")
    return path, ov


def _cross_checks(scn: Scenario) -> None:
    st = scn.study
    if not st.f_max_hz > st.f_min_hz:
        raise ScenarioError(f"study: empty band, f_max_hz={st.f_max_hz:g} must exceed f_min_hz={st.f_min_hz:g}",
                            parameter="study")
    r = scn.rotor
    for name in ("driven_shaft_length_m", "driving_shaft_length_m"):
        if not r.outboard_bearing_offset_m < getattr(r, name):
            raise ScenarioError(f"rotor.outboard_bearing_offset_m must be smaller than rotor.{name}",
                                parameter="rotor.outboard_bearing_offset_m")
    h = scn.housing
    if len(h.mount_y_m) != len(h.mount_x_m):
        raise ScenarioError(f"housing.mount_y_m must have one entry per housing.mount_x_m entry (a foot each), "
                            f"got {len(h.mount_y_m)} and {len(h.mount_x_m)}", parameter="housing.mount_y_m")
    if len(scn.time.te_phases_deg) != len(scn.time.te_harmonics_m):
        raise ScenarioError("time.te_phases_deg must have one entry per time.te_harmonics_m entry",
                            parameter="time.te_phases_deg")


def load_scenario(path=None, overrides=()) -> Scenario:
    """Built-in baseline, then the file at ``path`` (if any), then each ``section.key=value``.

    Parameters
    ----------
    path : str or os.PathLike, optional
        A scenario TOML file.
    overrides : sequence of str
        ``"section.key=value"`` entries, applied in order (the value read as TOML).

    Raises
    ------
    avc.ScenarioError
        A missing or unreadable file, an unknown key, a value out of its range.
    avc.InputTypeError
        ``path`` not a path, ``overrides`` not a sequence of str.
    """
    path, overrides = _check_sources(path, overrides)
    values = _load_values(ROTOR_SCHEMA, builtin_path(), path, overrides)
    made = {s: cls(**values[s]) for s, cls in SECTIONS.items()}
    made["rotor"] = RotorParams(**values["rotor"], housing=made.pop("housing"))
    scn = Scenario(name=values.get("name", "baseline"), **made)
    _cross_checks(scn)
    return scn


def to_toml(scn: Scenario) -> str:
    """Write a scenario back as TOML (every value explicit), so a run can be repeated."""
    lines = [f'name = "{scn.name}"', ""]
    for section in SECTIONS:
        lines.append(f"[{section}]")
        obj = getattr(scn, section)
        for name in ROTOR_SCHEMA[section]:       # the keys (rotor.housing is its own section)
            lines.append(f"{name} = {_toml_value(getattr(obj, name))}")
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


# ------------------------------------------------------------------------------------------------
# the absorber scenario (Jin et al. 2022)
# ------------------------------------------------------------------------------------------------
ABSORBER_BUILTIN = Path(__file__).with_name("scenarios") / "jin2022.toml"


@dataclass(frozen=True)
class AbsorberScenario:
    """Validated absorber scenario: ``params`` (the model, k0 = Table 1 value, k1 = 0) and the raw
    validated ``values`` (section -> key -> value, SI; lists as lists) for the study settings."""

    name: str
    params: "AbsorberParams"  # noqa: F821 - plant.absorber is imported on use (it loads numba)
    values: dict

    def get(self, section: str, key: str):
        return self.values[section][key]


def load_absorber_scenario(path=None, overrides=()) -> AbsorberScenario:
    """Built-in jin2022.toml, then the file ``path`` (if given), then the ``--set`` overrides."""
    from plant.absorber import AbsorberParams

    values = _load_values(ABSORBER_SCHEMA, ABSORBER_BUILTIN, path, overrides)
    for sec in ABSORBER_SCHEMA:
        values[sec] = {k: list(v) if isinstance(v, tuple) else v for k, v in values[sec].items()}
    g, a, o, s = values["gear"], values["absorber"], values["operation"], values["slowflow"]
    ca = math.cos(math.radians(g["pressure_angle_deg"]))
    if o["k1_n_per_m"] >= min([g["k0_n_per_m"]] + values["time"]["k0_values_n_per_m"]):
        raise ScenarioError("operation.k1_n_per_m must be smaller than every k0 (mesh stiffness would turn negative)",
                            parameter="operation.k1_n_per_m")
    rp = g["module_m"] * g["pinion_teeth"] * ca / 2.0
    rg = g["module_m"] * g["gear_teeth"] * ca / 2.0
    w_g = rp * o["pinion_speed_rad_s"] / rg
    if a["k_n_per_m"] <= a["m_kg"] * w_g ** 2:
        raise ScenarioError("absorber.k_n_per_m must exceed m Omega^2 (centrifugal softening)",
                            parameter="absorber.k_n_per_m")
    try:
        params = AbsorberParams(
            ip_kg_m2=g["pinion_inertia_kg_m2"], ig_kg_m2=g["gear_inertia_kg_m2"], rp_m=rp, rg_m=rg,
            m_kg=a["m_kg"], r_m=a["r_m"], k0_n_per_m=g["k0_n_per_m"], k1_n_per_m=0.0,
            omega_mesh_rad_s=o["mesh_freq_rad_s"], cm_n_s_per_m=g["cm_n_s_per_m"],
            k_n_per_m=a["k_n_per_m"], c_n_s_per_m=a["c_n_s_per_m"], tg_n_m=o["tg_n_m"],
            omega_p_rad_s=o["pinion_speed_rad_s"], e0_m=o["e0_m"], e1_m=0.0,
            xi1_slow=s["xi1"], epsilon=s["epsilon"], a10=s["a10"])
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return AbsorberScenario(values.pop("name", "jin2022"), params, values)
