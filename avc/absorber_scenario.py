"""The absorber's scenario (built-in ``avc/scenarios/jin2022.toml``): load, validate, override.

Precedence: ``--set SECTION.KEY=VALUE`` > ``--scenario FILE`` > built-in. Every value is checked for
type, sign and range; an unknown section or key is an error naming it. SI units.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from avc.errors import ScenarioError
from avc.scenario import parse_override, read_toml  # one --set syntax and one file reader for all scenarios
from plant.absorber import AbsorberParams

BUILTIN = Path(__file__).with_name("scenarios") / "jin2022.toml"

# key -> (kind, lower bound, lower inclusive, upper bound); kind: float | int | floats
_POS, _NONNEG = (0.0, False), (0.0, True)
SCHEMA = {
    "gear": {
        "pinion_teeth": ("int", 1, True, 10000), "gear_teeth": ("int", 1, True, 10000),
        "pinion_mass_kg": ("float", *_POS, math.inf), "gear_mass_kg": ("float", *_POS, math.inf),
        "pinion_inertia_kg_m2": ("float", *_POS, math.inf), "gear_inertia_kg_m2": ("float", *_POS, math.inf),
        "module_m": ("float", *_POS, 1.0), "pressure_angle_deg": ("float", 0.0, False, 45.0),
        "face_width_m": ("float", *_POS, 10.0), "k0_n_per_m": ("float", *_POS, math.inf),
        "cm_n_s_per_m": ("float", *_NONNEG, math.inf),
    },
    "absorber": {
        "m_kg": ("float", *_POS, math.inf), "r_m": ("float", *_POS, 10.0),
        "k_n_per_m": ("float", *_POS, math.inf), "c_n_s_per_m": ("float", *_NONNEG, math.inf),
    },
    "operation": {
        "pinion_speed_rad_s": ("float", *_NONNEG, 1e6), "tg_n_m": ("float", -math.inf, True, math.inf),
        "k1_n_per_m": ("float", *_NONNEG, math.inf), "mesh_freq_rad_s": ("float", *_NONNEG, 1e8),
        "e0_m": ("float", -1.0, True, 1.0), "e1_m": ("float", *_NONNEG, 1.0),
    },
    "slowflow": {
        "epsilon": ("float", 0.0, False, 1.0), "xi1": ("float", *_NONNEG, 10.0),
        "a10": ("float", *_POS, 1.0), "t1_end": ("float", *_POS, 1e7),
        "fig6_xi2": ("floats", *_NONNEG, 10.0),
    },
    "time": {
        "k0_values_n_per_m": ("floats", *_POS, math.inf), "n_per_period": ("int", 8, True, 100000),
        "fig5_c_n_s_per_m": ("float", *_NONNEG, math.inf), "fig5_t_end_s": ("float", *_POS, 1e4),
        "fig5_window_s": ("float", *_POS, 1e3),
        "transient_c_n_s_per_m": ("floats", *_NONNEG, math.inf), "transient_t_end_s": ("float", *_POS, 1e4),
        "transient_window_s": ("float", *_POS, 1e3), "transient_kick_m": ("float", -1.0, True, 1.0),
        "ramp_s": ("float", *_POS, 10.0), "periodic_t_end_s": ("float", *_POS, 1e4),
        "te_t_end_s": ("float", *_POS, 1e4), "periodic_window_s": ("float", *_POS, 1e3),
    },
}


@dataclass(frozen=True)
class AbsorberScenario:
    """Validated absorber scenario: ``params`` (the model, k0 = Table 1 value, k1 = 0) and the raw
    validated ``values`` (section -> key -> value, SI) for the study settings."""

    name: str
    params: AbsorberParams
    values: dict

    def get(self, section: str, key: str):
        return self.values[section][key]


def _check(key: str, value, spec):
    kind, lo, lo_incl, hi = spec
    if kind == "floats":
        if not isinstance(value, list) or not value:
            raise ScenarioError(f"{key}: expected a non-empty list of numbers, got {value!r}")
        return [_check(f"{key}[{i}]", v, ("float", lo, lo_incl, hi)) for i, v in enumerate(value)]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key}: expected a number, got {value!r}")
    if kind == "int":
        if isinstance(value, float) and not value.is_integer():
            raise ScenarioError(f"{key}: expected a whole number, got {value!r}")
        value = int(value)
    else:
        value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{key}: must be finite, got {value!r}")
    if value < lo or (value == lo and not lo_incl) or value > hi:
        lb = "[" if lo_incl else "("
        raise ScenarioError(f"{key}: {value!r} is out of range; allowed {lb}{lo:g}, {hi:g}]")
    return value


def _apply(values: dict, table: dict, origin: str) -> None:
    for section, sub in table.items():
        if section == "name":
            if not isinstance(sub, str):
                raise ScenarioError(f"name: expected a string, got {sub!r}")
            values["name"] = sub
            continue
        if section not in SCHEMA:
            raise ScenarioError(f"{origin}: unknown section [{section}]; allowed: {', '.join(SCHEMA)}")
        if not isinstance(sub, dict):
            raise ScenarioError(f"{origin}: [{section}] must be a table")
        for key, val in sub.items():
            if key not in SCHEMA[section]:
                raise ScenarioError(f"{origin}: unknown key {section}.{key}; allowed in [{section}]: "
                                    f"{', '.join(sorted(SCHEMA[section]))}")
            values[section][key] = _check(f"{section}.{key}", val, SCHEMA[section][key])


def load_absorber_scenario(path=None, overrides=()) -> AbsorberScenario:
    """Built-in scenario, then the file ``path`` (if given), then the ``--set`` overrides."""
    values: dict = {s: {} for s in SCHEMA}
    _apply(values, read_toml(BUILTIN), "built-in jin2022.toml")
    missing = [f"{s}.{k}" for s in SCHEMA for k in SCHEMA[s] if k not in values[s]]
    if missing:  # pragma: no cover - the built-in file is complete
        raise ScenarioError(f"built-in scenario lacks {', '.join(missing)}")
    if path is not None:
        _apply(values, read_toml(path), str(path))
    for text in overrides or ():
        section, name, value = parse_override(text)
        _apply(values, {section: {name: value}}, "--set")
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
