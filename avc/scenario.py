"""Scenarios: a TOML file validated against one schema type into frozen values.

Two scenario kinds share everything here: the geared rotor (built-in ``avc/scenarios/baseline.toml``,
validated into the frozen dataclasses below; :func:`load_scenario`) and the internal-resonance
absorber of Jin et al. 2022 (built-in ``avc/scenarios/jin2022.toml``; :func:`load_absorber_scenario`).

* One schema type: every key is a :class:`Key` (kind, closed/open bounds, choices, unit, whether inf
  is allowed, a one-line description); ``ROTOR_SCHEMA`` and ``ABSORBER_SCHEMA`` map section -> name
  -> Key. Every physical key has a plausible range for a single-stage gear transmission test rig;
  a value outside it is a ScenarioError naming the key, the value and the range (one line).
* One precedence rule: ``--set SECTION.NAME=VALUE`` > scenario file > built-in file.
* One ``--set`` parser (:func:`parse_override`) and one TOML reader (:func:`read_toml`).

Keys are ``section.name``; ``avc modes --list-keys`` lists the rotor's with unit and range. SI units.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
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

KINDS = ("float", "int", "str", "floats", "bool")


# ------------------------------------------------------------------------------------------------
# the schema type
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Key:
    """One scenario key.

    ``kind``: "float" | "int" | "str" | "floats" (a list of floats) | "bool". Numbers (and every entry
    of a "floats" list) must lie in ``lower``..``upper``, each end closed unless ``lower_open`` /
    ``upper_open``; ``off`` is one more value accepted outside the range, meaning "off" (e.g. 0).
    ``allow_inf``: whether +-inf is accepted (nan never is). "floats" lists hold ``min_items`` to
    ``max_items`` entries. "str" keys take one of ``choices``. ``unit``: SI unit ("-" = none).
    """

    kind: str
    unit: str = "-"
    lower: float = -math.inf
    upper: float = math.inf
    lower_open: bool = False
    upper_open: bool = False
    choices: tuple = ()
    allow_inf: bool = False
    off: float | None = None
    min_items: int = 1
    max_items: int = 64
    description: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Key.kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if not self.lower <= self.upper:
            raise ValueError(f"Key: lower {self.lower!r} exceeds upper {self.upper!r}")
        if self.kind == "str" and not self.choices:
            raise ValueError("Key: a str key needs its choices")
        if not 0 <= self.min_items <= self.max_items:
            raise ValueError(f"Key: bad item counts {self.min_items}..{self.max_items}")

    @property
    def numeric(self) -> bool:
        return self.kind in ("float", "int", "floats")

    def range_text(self) -> str:
        """The allowed values as one short string, e.g. ``[1e+05, 1e+10]`` or ``one of: in, out``."""
        if self.kind == "str":
            return "one of: " + ", ".join(self.choices)
        if self.kind == "bool":
            return "true or false"
        text = self._interval_text()
        if self.kind == "floats":
            n = (f"{self.min_items}" if self.min_items == self.max_items
                 else f"{self.min_items}-{self.max_items}")
            text = f"{n} entries, each {text}"
        return text

    def _interval_text(self) -> str:
        lb = "(" if self.lower_open else "["
        rb = ")" if self.upper_open else "]"
        text = f"{lb}{self.lower:g}, {self.upper:g}{rb}"
        return text if self.off is None else f"{self.off:g} (off) or {text}"

    def check(self, key: str, value):
        """``value`` validated and coerced (int, float, str, bool, or a tuple of floats); else a
        one-line ScenarioError naming ``key``, the value and what is allowed."""
        if self.kind == "str":
            if not isinstance(value, str):
                raise ScenarioError(f"{key}: expected a string, got {value!r}")
            if value not in self.choices:
                raise ScenarioError(f"{key}: {value!r} is not allowed; allowed: {', '.join(self.choices)}")
            return value
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ScenarioError(f"{key}: expected true or false, got {value!r}")
            return value
        if self.kind == "floats":
            if not isinstance(value, (list, tuple)) or len(value) == 0:
                raise ScenarioError(f"{key}: expected a non-empty list of numbers, got {value!r}")
            if not self.min_items <= len(value) <= self.max_items:
                raise ScenarioError(f"{key}: {len(value)} entries; allowed {self.min_items} to "
                                    f"{self.max_items}")
            return tuple(self._number(f"{key}[{i}]", v, float) for i, v in enumerate(value))
        return self._number(key, value, int if self.kind == "int" else float)

    def _number(self, key, value, kind):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{key}: expected a number, got {value!r}")
        if math.isnan(value) or (math.isinf(value) and not self.allow_inf):
            raise ScenarioError(f"{key}: must be finite, got {value!r}")
        if kind is int:
            if not (isinstance(value, int) or float(value).is_integer()):
                raise ScenarioError(f"{key}: expected a whole number, got {value!r}")
            value = int(value)
        else:
            value = float(value)
        if self.off is not None and value == self.off:
            return value
        lo, hi = self.lower, self.upper
        if (value <= lo if self.lower_open else value < lo) or (value >= hi if self.upper_open else value > hi):
            unit = "" if self.unit == "-" else f" {self.unit}"
            raise ScenarioError(f"{key}: {value!r} is out of range; allowed {self._interval_text()}{unit}")
        return value


def _f(lo, hi, unit, desc, **kw) -> Key:
    """A float key in the closed range [lo, hi] (``lower_open=True`` etc. to open an end)."""
    return Key("float", unit, lo, hi, description=desc, **kw)


def _i(lo, hi, desc, unit="-") -> Key:
    return Key("int", unit, lo, hi, description=desc)


def _s(choices, desc) -> Key:
    return Key("str", choices=tuple(choices), description=desc)


def _fl(lo, hi, unit, desc, max_items=64) -> Key:
    return Key("floats", unit, lo, hi, max_items=max_items, description=desc)


# ------------------------------------------------------------------------------------------------
# the two schemas: plausible ranges for a single-stage gear transmission test rig, generous (an
# order of magnitude or more around the baseline where physics allows), always holding the
# baseline, the parametric study (shaft d = 6.35-12.7 mm, K_b x0.5 and x2) and the jin2022 cases
# ------------------------------------------------------------------------------------------------
_TEETH = (8, 500)
ROTOR_SCHEMA = {
    "rotor": {
        "driven_shaft_length_m": _f(0.02, 2.0, "m", "L_S1, driven shaft length between the couplings"),
        "driving_shaft_length_m": _f(0.02, 2.0, "m", "L_S2, driving shaft length between the couplings"),
        "shaft_radius_m": _f(0.5e-3, 50e-3, "m", "R_s, plain shaft radius (both shafts)"),
        "stub_radius_m": _f(1e-3, 0.1, "m", "R_ls, motor and load stub shaft radius"),
        "stub_length_m": _f(5e-3, 0.5, "m", "L_ls, motor and load stub shaft length"),
        "bearing_k_n_per_m": _f(1e5, 1e10, "N/m", "K_b, radial stiffness of each of the four bearings"),
        "bearing_tilt_k_nm_per_rad": _f(0.0, 1e7, "N m/rad", "K_btheta, tilt stiffness on theta_x to ground"),
        "gear_mass_kg": _f(0.01, 50.0, "kg", "m_g, driven gear mass"),
        "pinion_mass_kg": _f(0.01, 50.0, "kg", "m_p, pinion mass"),
        "gear_base_radius_m": _f(5e-3, 0.5, "m", "R_g, gear base radius"),
        "pinion_base_radius_m": _f(5e-3, 0.5, "m", "R_p, pinion base radius"),
        "polar_inertia_factor": _f(0.1, 1.0, "-", "I_y = factor m R^2 (0.5 solid disc, 1 thin ring)"),
        "face_width_m": _f(1e-3, 0.2, "m", "W_f, face width (only in I_x = I_y/2 + m W_f^2/12)"),
        "mesh_k_n_per_m": _f(1e6, 1e10, "N/m", "K_m, mesh stiffness along the line of action"),
        "coupling_mass_kg": _f(1e-3, 20.0, "kg", "m_c, coupling mass"),
        "coupling_inertia_kg_m2": _f(1e-7, 0.1, "kg m^2", "I_c, coupling polar inertia"),
        "torque_transducer_inertia_kg_m2": _f(0.0, 0.1, "kg m^2", "I_tt, torque transducer inertia on the load node"),
        "motor_inertia_kg_m2": _f(1e-6, 10.0, "kg m^2", "I_m, motor rotor inertia"),
        "load_inertia_kg_m2": _f(1e-6, 10.0, "kg m^2", "I_d, load (brake) inertia"),
        "housing_mass_kg": _f(1.0, 1e4, "kg", "m_h, rigid 1-DOF housing mass"),
        "youngs_modulus_pa": _f(1e9, 1e12, "Pa", "E of the shafts"),
        "shear_modulus_pa": _f(4e8, 5e11, "Pa", "G of the shafts"),
        "density_kg_m3": _f(500.0, 25000.0, "kg/m^3", "density of the shafts"),
        "modal_damping": _f(1e-4, 0.5, "-", "zeta on every elastic mode (> 0: undamped mode on the mesh is infinite)"),
        "outboard_bearing_offset_m": _f(1e-3, 1.0, "m", "a_o, coupling end to outboard bearing (< each shaft length)"),
        "gear_position_fraction": _f(0.05, 0.95, "-", "gear position between Bout (0) and Bin (1)"),
        "c4_side": _s(("in", "out"), "concept-4 added bearing on the inboard or outboard side of the gear"),
        "conn_lateral": _s(("clamped", "free"), "stub far ends clamped laterally, or free (torsion only)"),
        "concept2_isolator_hz": _f(1.0, 1000.0, "Hz", "concept 2: k_t = I_yg (2 pi f)^2"),
        "element_refinement": _i(1, 64, "split every shaft element into N (1 = the paper's 75 DOF)"),
    },
    "piezo": {
        "v_max_v": _f(10.0, 1e4, "V", "maximum stack voltage"),
        "stroke_m": _f(1e-7, 1e-3, "m", "free stroke at v_max_v"),
        "length_m": _f(1e-3, 0.5, "m", "stack length"),
        "diameter_m": _f(1e-3, 0.2, "m", "stack diameter"),
        "capacitance_f": _f(1e-10, 1e-4, "F", "stack capacitance"),
        "stiffness_n_per_m": _f(1e5, 1e10, "N/m", "K_p, stack stiffness"),
        "resonance_hz": _f(1e3, 1e6, "Hz", "stack resonance"),
        "coupling_k2": _f(0.01, 0.95, "-", "k^2, electromechanical coupling"),
    },
    "excitation": {
        "te_amplitude_m": _f(1e-9, 1e-3, "m", "TE amplitude at the mesh frequency (frequency domain)"),
    },
    "study": {
        "f_min_hz": _f(1.0, 5e4, "Hz", "band start of the concept study"),
        "f_max_hz": _f(1.0, 5e4, "Hz", "band end of the concept study (> f_min_hz)"),
        "points": _i(2, 200001, "number of frequency points"),
        "variant": _s(("single", "reaction"), "single (paper, Eq. 13) or reaction (force pair on the housing)"),
    },
    "time": {
        "fs_hz": _f(1e3, 2e5, "Hz", "controller and plant sample rate"),
        "pinion_teeth": _i(*_TEETH, "pinion tooth count"),
        "gear_teeth": _i(*_TEETH, "gear tooth count (mesh frequency = teeth x shaft speed)"),
        "te_harmonics_m": _fl(0.0, 1e-3, "m", "TE amplitude e_h of mesh harmonic h = 1, 2, ...", max_items=20),
        "te_phases_deg": _fl(-360.0, 360.0, "deg", "TE phase phi_h, one per harmonic", max_items=20),
        "delay_samples": _i(0, 1000, "computational delay between error sample and actuator update", "samples"),
        "truncate_above_hz": _f(100.0, 1e6, "Hz", "drop modes above this, static correction kept (0 = keep all)",
                                off=0.0),
    },
    "absorber_on_rotor": {
        "mass_kg": _f(1e-4, 5.0, "kg", "m_a, absorber mass"),
        "radius_m": _f(1e-3, 0.3, "m", "r_a, absorber eccentricity"),
        "damping_ratio": _f(1e-4, 0.5, "-", "xi_a, absorber damping ratio"),
        "target_mode": _s(("mesh", "torsion"), "mode the absorber is tuned to: mesh (~6.9 kHz) or torsion (~192 Hz)"),
    },
}

_DAMP_NS = (0.0, 1e4, "N s/m")
_T_END = (1e-3, 100.0, "s")
_WINDOW = (1e-4, 10.0, "s")
ABSORBER_SCHEMA = {
    "gear": {
        "pinion_teeth": _i(*_TEETH, "pinion tooth count z_p"),
        "gear_teeth": _i(*_TEETH, "gear tooth count z_g"),
        "pinion_mass_kg": _f(0.01, 50.0, "kg", "pinion mass (not used by the torsional model)"),
        "gear_mass_kg": _f(0.01, 50.0, "kg", "gear mass (not used by the torsional model)"),
        "pinion_inertia_kg_m2": _f(1e-7, 1.0, "kg m^2", "I_p, pinion polar inertia"),
        "gear_inertia_kg_m2": _f(1e-7, 1.0, "kg m^2", "I_g, gear polar inertia"),
        "module_m": _f(0.5e-3, 20e-3, "m", "module (base radius = module z cos(alpha)/2)"),
        "pressure_angle_deg": _f(10.0, 35.0, "deg", "pressure angle alpha"),
        "face_width_m": _f(1e-3, 0.2, "m", "tooth width (not used)"),
        "k0_n_per_m": _f(1e6, 1e10, "N/m", "k0, mean mesh stiffness"),
        "cm_n_s_per_m": _f(*_DAMP_NS, "c_m, mesh damping"),
    },
    "absorber": {
        "m_kg": _f(1e-4, 5.0, "kg", "m, absorber mass"),
        "r_m": _f(1e-3, 0.3, "m", "r, absorber eccentricity"),
        "k_n_per_m": _f(1e3, 1e10, "N/m", "k, absorber stiffness (> m Omega_g^2)"),
        "c_n_s_per_m": _f(*_DAMP_NS, "c, absorber damping"),
    },
    "operation": {
        "pinion_speed_rad_s": _f(0.0, 1e4, "rad/s", "pinion speed"),
        "tg_n_m": _f(-1e4, 1e4, "N m", "load torque T_g"),
        "k1_n_per_m": _f(0.0, 1e10, "N/m", "k1, mesh stiffness variation (< every k0)"),
        "mesh_freq_rad_s": _f(0.0, 1e6, "rad/s", "omega_m, mesh frequency"),
        "e0_m": _f(-1e-3, 1e-3, "m", "e0, static transmission error"),
        "e1_m": _f(0.0, 1e-3, "m", "e1, TE amplitude (case te)"),
    },
    "slowflow": {
        "epsilon": _f(1e-4, 0.5, "-", "epsilon, small bookkeeping parameter"),
        "xi1": _f(1e-5, 1.0, "-", "xi1, gear-pair damping ratio of the slow flow (> 0)"),
        "a10": _f(1e-8, 0.1, "-", "a1(0), initial slow-flow amplitude"),
        "t1_end": _f(1.0, 1e5, "-", "end of the slow time T1"),
        "fig6_xi2": _fl(1e-5, 1.0, "-", "absorber damping ratios xi2 of Fig. 6 (> 0)"),
    },
    "time": {
        "k0_values_n_per_m": _fl(1e6, 1e10, "N/m", "k0 of the time-domain cases, the first is the main one"),
        "n_per_period": _i(8, 4096, "RK4 steps per period of the highest frequency"),
        "fig5_c_n_s_per_m": _f(*_DAMP_NS, "absorber damping c of Fig. 5"),
        "fig5_t_end_s": _f(*_T_END, "duration of case fig5"),
        "fig5_window_s": _f(*_WINDOW, "amplitude window of case fig5"),
        "transient_c_n_s_per_m": _fl(*_DAMP_NS, "absorber damping values c of the transient case (Fig. 10)"),
        "transient_t_end_s": _f(*_T_END, "duration of case transient"),
        "transient_window_s": _f(*_WINDOW, "amplitude window of case transient"),
        "transient_kick_m": _f(-1e-3, 1e-3, "m", "initial kick along the line of action (reading A)"),
        "ramp_s": _f(1e-5, 10.0, "s", "speed ramp time (readings B, C)"),
        "periodic_t_end_s": _f(*_T_END, "duration of case periodic"),
        "te_t_end_s": _f(*_T_END, "duration of case te"),
        "periodic_window_s": _f(*_WINDOW, "amplitude window of cases periodic and te"),
    },
}


def all_keys(schema=None) -> list:
    """Every ``section.name`` of a schema (default: the rotor scenario's), in file order."""
    schema = ROTOR_SCHEMA if schema is None else schema
    return [f"{s}.{k}" for s, sec in schema.items() for k in sec]


def schema_key(key: str, schema=None) -> Key:
    """The :class:`Key` of ``section.name``."""
    section, name = key.split(".", 1)
    return (ROTOR_SCHEMA if schema is None else schema)[section][name]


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
def _apply(schema: dict, values: dict, table: dict, origin: str) -> None:
    """Validate ``table`` (section -> name -> value, plus an optional top-level ``name``) against
    ``schema`` into ``values`` in place."""
    for section, sub in table.items():
        if section == "name":
            if not isinstance(sub, str):
                raise ScenarioError(f"name: expected a string, got {sub!r}")
            values["name"] = sub
            continue
        if section not in schema:
            raise ScenarioError(f"{origin}: unknown section [{section}]; allowed: {', '.join(schema)}")
        if not isinstance(sub, dict):
            raise ScenarioError(f"{origin}: [{section}] must be a table")
        for name, val in sub.items():
            key = f"{section}.{name}"
            if name not in schema[section]:
                raise ScenarioError(f"{origin}: unknown key {key!r}; allowed in [{section}]: "
                                    f"{', '.join(sorted(schema[section]))}")
            values[section][name] = schema[section][name].check(key, val)


def _load_values(schema: dict, builtin: Path, path, overrides) -> dict:
    """Built-in file (must hold every key), then the file ``path`` (if any), then each ``--set``."""
    values: dict = {s: {} for s in schema}
    _apply(schema, values, read_toml(builtin), f"built-in {builtin.name}")
    missing = [k for k in all_keys(schema) if k.split(".")[1] not in values[k.split(".")[0]]]
    if missing:
        raise ScenarioError(f"built-in {builtin.name} lacks {', '.join(missing)}")
    if path is not None:
        _apply(schema, values, read_toml(path), str(path))
    for text in overrides or ():
        section, name, value = parse_override(text)
        _apply(schema, values, {section: {name: value}}, "--set")
    return values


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
    """A scenario file as a dict; a missing file, a directory, an unreadable or non-UTF-8 file and a
    TOML syntax error are each a one-line ScenarioError naming the file."""
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(f"--scenario {path}: is a directory, expected a TOML file")
    if not path.is_file():
        raise ScenarioError(f"--scenario: file not found: {path}")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"--scenario {path}: not UTF-8 text (byte {exc.start}: "
                            f"{exc.object[exc.start:exc.start + 1]!r}); TOML files are UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        msg = " ".join(str(exc).split())
        raise ScenarioError(f"--scenario {path}: not valid TOML ({msg})") from None
    except OSError as exc:
        raise ScenarioError(f"--scenario {path}: cannot read ({exc.strerror})") from None


# ------------------------------------------------------------------------------------------------
# the rotor scenario
# ------------------------------------------------------------------------------------------------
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


def load_scenario(path=None, overrides=()) -> Scenario:
    """Built-in baseline, then the file at ``path`` (if any), then each ``section.key=value``."""
    values = _load_values(ROTOR_SCHEMA, builtin_path(), path, overrides)
    scn = Scenario(name=values.get("name", "baseline"),
                   **{s: cls(**values[s]) for s, cls in SECTIONS.items()})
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
        raise ScenarioError("operation.k1_n_per_m must be smaller than every k0 (mesh stiffness would turn negative)")
    rp = g["module_m"] * g["pinion_teeth"] * ca / 2.0
    rg = g["module_m"] * g["gear_teeth"] * ca / 2.0
    w_g = rp * o["pinion_speed_rad_s"] / rg
    if a["k_n_per_m"] <= a["m_kg"] * w_g ** 2:
        raise ScenarioError("absorber.k_n_per_m must exceed m Omega^2 (centrifugal softening)")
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
