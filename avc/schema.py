"""The scenario schema: one :class:`Key` type (kind, closed/open bounds, choices, unit, whether inf is
allowed, a one-line description) and the two key tables, ``ROTOR_SCHEMA`` and ``ABSORBER_SCHEMA``
(section -> name -> Key). Every physical key has a plausible range for a single-stage gear
transmission test rig; a value outside it is a ScenarioError naming the key, the value and the range
(one line). Loading, ``--set`` and TOML writing are in :mod:`avc.scenario`. SI units.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from avc.errors import ScenarioError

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
        def num(x):
            return str(int(x)) if self.kind == "int" and math.isfinite(x) else f"{x:g}"
        text = f"{lb}{num(self.lower)}, {num(self.upper)}{rb}"
        return text if self.off is None else f"{self.off:g} (off) or {text}"

    def check(self, key: str, value):
        """``value`` validated and coerced (int, float, str, bool, or a tuple of floats); else a
        one-line ScenarioError naming ``key``, the value and what is allowed."""
        if self.kind == "str":
            if not isinstance(value, str):
                raise ScenarioError(f"{key}: expected a string, got {value!r}", parameter=key)
            if value not in self.choices:
                raise ScenarioError(f"{key}: {value!r} is not allowed; allowed: {', '.join(self.choices)}",
                                    parameter=key)
            return value
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ScenarioError(f"{key}: expected true or false, got {value!r}", parameter=key)
            return value
        if self.kind == "floats":
            if not isinstance(value, (list, tuple)) or len(value) == 0:
                raise ScenarioError(f"{key}: expected a non-empty list of numbers, got {value!r}", parameter=key)
            if not self.min_items <= len(value) <= self.max_items:
                raise ScenarioError(f"{key}: {len(value)} entries; allowed {self.min_items} to "
                                    f"{self.max_items}", parameter=key)
            return tuple(self._number(f"{key}[{i}]", v, float) for i, v in enumerate(value))
        return self._number(key, value, int if self.kind == "int" else float)

    def _number(self, key, value, kind):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{key}: expected a number, got {value!r}", parameter=key)
        unit = "" if self.unit == "-" else f" {self.unit}"
        if kind is int:
            # 901.0 is refused, not read as 901: a count written as a float is most often a typo
            if not isinstance(value, int):
                raise ScenarioError(f"{key}: expected a whole number (no decimal point) in "
                                    f"{self._interval_text()}{unit}, got {value!r}", parameter=key)
        elif isinstance(value, int):
            try:
                value = float(value)
            except OverflowError:           # an integer beyond the float range (e.g. 10**400)
                raise ScenarioError(f"{key}: an integer of {len(str(abs(value)))} digits is out of range; allowed "
                                    f"{self._interval_text()}{unit}", parameter=key) from None
        if isinstance(value, float) and (math.isnan(value) or (math.isinf(value) and not self.allow_inf)):
            raise ScenarioError(f"{key}: must be finite, got {value!r}", parameter=key)
        if self.off is not None and value == self.off:
            return value
        lo, hi = self.lower, self.upper
        if (value <= lo if self.lower_open else value < lo) or (value >= hi if self.upper_open else value > hi):
            raise ScenarioError(f"{key}: {value!r} is out of range; allowed {self._interval_text()}{unit}",
                                parameter=key)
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
        "bearing_tilt_k_nm_per_rad": _f(0.0, 1e7, "N m/rad", "K_btheta, tilt stiffness on theta_x (to ground, or the rigid housing)"),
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
        "housing_mass_kg": _f(1.0, 1e4, "kg", "m_h, housing mass (1-DOF point or rigid body, see [housing])"),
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
    "housing": {
        "model": _s(("point", "rigid"), "point: the paper's 1-DOF mass; rigid: bounce u_z, rotations phi_x, phi_y"),
        "body": _s(("shell", "solid"), "rigid housing inertia: thin-walled box (shell) or solid box"),
        "length_x_m": _f(0.01, 5.0, "m", "rigid housing: outer dimension across the shafts (x)"),
        "length_y_m": _f(0.01, 5.0, "m", "rigid housing: outer dimension along the shafts (y)"),
        "length_z_m": _f(0.01, 5.0, "m", "rigid housing: outer dimension along the line of action (z)"),
        "cm_offset_x_m": _f(-2.0, 2.0, "m", "rigid housing: centre of mass from the bearing layout's centre, x"),
        "cm_offset_y_m": _f(-2.0, 2.0, "m", "rigid housing: centre of mass from the bearing layout's centre, y"),
        "mount_k_n_per_m": _f(1e3, 1e10, "N/m", "z stiffness of each foot to ground (0 = no mounts, the paper)",
                              off=0.0),
        "mount_x_m": _fl(-5.0, 5.0, "m", "x of each foot from the housing's centre of mass", max_items=16),
        "mount_y_m": _fl(-5.0, 5.0, "m", "y of each foot from the centre of mass (one per mount_x_m)",
                         max_items=16),
        "mount_damping": _f(1e-4, 0.5, "-", "modal damping of the housing modes when there are mounts"),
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
        # the absorber works through the gear's spin (its Q term is m r Omega^2): a standing gear has none
        "pinion_speed_rad_s": _f(1.0, 1e4, "rad/s", "pinion speed (> 0: the absorber acts through the spin)"),
        "tg_n_m": _f(-1e4, 1e4, "N m", "load torque T_g"),
        "k1_n_per_m": _f(0.0, 1e10, "N/m", "k1, mesh stiffness variation (< every k0)"),
        "mesh_freq_rad_s": _f(1.0, 1e6, "rad/s", "omega_m, mesh frequency (teeth x speed, > 0)"),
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
