"""Scenario loading: the built-in baseline, precedence, validation, round trip."""
import math
import tomllib

import pytest

from avc.errors import ScenarioError
from avc.scenario import Scenario, all_keys, builtin_path, load_scenario, to_toml


def test_builtin_toml_equals_the_dataclass_defaults_and_lists_every_key():
    assert load_scenario() == Scenario()
    data = tomllib.loads(builtin_path().read_text())
    keys = {f"{s}.{k}" for s, tab in data.items() if isinstance(tab, dict) for k in tab}
    assert keys == set(all_keys())


def test_precedence_set_over_file_over_builtin(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('name = "mine"\n[rotor]\nbearing_k_n_per_m = 3e7\nmesh_k_n_per_m = 2e8\n')
    s = load_scenario(f, ["rotor.bearing_k_n_per_m=4e7"])
    assert s.name == "mine"
    assert s.rotor.bearing_k_n_per_m == 4e7      # --set wins
    assert s.rotor.mesh_k_n_per_m == 2e8         # file over built-in
    assert s.rotor.housing_mass_kg == 100.0      # built-in


def test_round_trip_through_toml(tmp_path):
    s = load_scenario(None, ["study.variant=reaction", "time.te_harmonics_m=[1e-5, 2e-6]",
                             "time.te_phases_deg=[0, 90]"])
    f = tmp_path / "again.toml"
    f.write_text(to_toml(s))
    assert load_scenario(f) == s


@pytest.mark.parametrize("override, field", [
    ("rotor.bearing_k_n_per_m=-1", "rotor.bearing_k_n_per_m"),
    ("rotor.mesh_k_n_per_m=nan", "rotor.mesh_k_n_per_m"),
    ("rotor.shaft_radius_m=inf", "rotor.shaft_radius_m"),
    ("rotor.bogus=1", "rotor.bogus"),
    ("nosection.x=1", "nosection"),
    ("study.variant=sideways", "study.variant"),
    ("rotor.modal_damping=\"high\"", "rotor.modal_damping"),
    ("rotor.element_refinement=1.5", "rotor.element_refinement"),
    ("study.f_max_hz=50", "f_max_hz"),
    ("rotor.outboard_bearing_offset_m=0.3", "outboard_bearing_offset_m"),
    ("time.te_phases_deg=[0, 1]", "te_phases_deg"),
    ("bearing_k=3", "section.name"),
])
def test_bad_values_name_the_field(override, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        load_scenario(None, [override])


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


# ------------------------------------------------------------------------------------------------
# one schema type for both scenario kinds (issues 9, 10)
# ------------------------------------------------------------------------------------------------
import json  # noqa: E402
from dataclasses import fields  # noqa: E402

from avc.studies.frequency import PARAMETRIC_CASES  # noqa: E402
from plant.rotor import RotorParams  # noqa: E402
from avc.scenario import (ABSORBER_BUILTIN, ABSORBER_SCHEMA, ROTOR_SCHEMA, SECTIONS,  # noqa: E402
                          AbsorberScenario, Key, load_absorber_scenario, read_toml)

SCHEMAS = {"rotor": (ROTOR_SCHEMA, builtin_path()), "absorber": (ABSORBER_SCHEMA, ABSORBER_BUILTIN)}
PY_TYPE = {"float": float, "int": int, "str": str, "floats": tuple, "bool": bool}


def _keys(kind):
    schema = SCHEMAS[kind][0]
    return [(kind, s, k, spec) for s, sec in schema.items() for k, spec in sec.items()]


ALL_KEYS = _keys("rotor") + _keys("absorber")


def _load(kind, overrides):
    return (load_scenario if kind == "rotor" else load_absorber_scenario)(None, overrides)


def _literal(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]" if isinstance(v, (list, tuple)) else repr(v)


def test_rotor_schema_matches_the_dataclasses_field_for_field_and_kind_for_kind():
    assert list(ROTOR_SCHEMA) == list(SECTIONS)
    for s, cls in SECTIONS.items():
        # the rotor carries section [housing] as its field rotor.housing (every model builder sees it)
        own = [f for f in fields(cls) if not (cls is RotorParams and f.name == "housing")]
        assert list(ROTOR_SCHEMA[s]) == [f.name for f in own], s
        for f in own:
            assert isinstance(f.default, PY_TYPE[ROTOR_SCHEMA[s][f.name].kind]), f"{s}.{f.name}"


def test_both_builtin_files_hold_exactly_the_schema_keys():
    for kind, (schema, path) in SCHEMAS.items():
        data = read_toml(path)
        keys = {f"{s}.{k}" for s, tab in data.items() if isinstance(tab, dict) for k in tab}
        assert keys == set(all_keys(schema)), kind


def test_both_builtin_scenarios_validate():
    assert load_scenario() == Scenario()
    a = load_absorber_scenario()
    assert isinstance(a, AbsorberScenario) and a.name == "jin2022"
    # the jin2022 values come through unchanged (lists stay lists)
    data = read_toml(ABSORBER_BUILTIN)
    for s, sec in ABSORBER_SCHEMA.items():
        for k in sec:
            assert a.get(s, k) == data[s][k], f"{s}.{k}"


@pytest.mark.parametrize("kind, section, name, spec", ALL_KEYS, ids=lambda x: x if isinstance(x, str) else "")
def test_every_key_has_unit_description_and_its_builtin_value_inside_a_finite_range(kind, section, name, spec):
    value = read_toml(SCHEMAS[kind][1])[section][name]
    key = f"{section}.{name}"
    assert spec.unit and spec.description, key
    assert spec.check(key, value) == (tuple(value) if isinstance(value, list) else value)
    if spec.numeric:
        # every physical key has a plausible (finite) range that holds the built-in value
        assert math.isfinite(spec.lower) and math.isfinite(spec.upper), key
        for v in (value if isinstance(value, list) else [value]):
            assert v == spec.off or spec.lower <= v <= spec.upper, key
    else:
        assert value in spec.choices or spec.kind == "bool"


def _outside(spec):
    """Values just outside each finite bound (the bound itself for an open end)."""
    out = []
    for bound, is_open, sign in ((spec.lower, spec.lower_open, -1), (spec.upper, spec.upper_open, +1)):
        if not math.isfinite(bound):
            continue
        if is_open:
            v = bound
        elif spec.kind == "int":
            v = int(bound) + sign
        else:
            v = bound + sign * max(abs(bound) * 1e-6, 1e-12)
        if v != spec.off:
            out.append(v)
    return out


BOUND_CASES = [(kind, f"{s}.{k}", spec, v) for kind, s, k, spec in ALL_KEYS if spec.numeric for v in _outside(spec)]


@pytest.mark.parametrize("kind, key, spec, value", BOUND_CASES, ids=[f"{c[1]}={c[3]!r}" for c in BOUND_CASES])
def test_a_value_just_outside_each_bound_is_refused_naming_key_value_and_range(kind, key, spec, value):
    literal = _literal([value]) if spec.kind == "floats" else _literal(value)
    with pytest.raises(ScenarioError) as exc:
        _load(kind, [f"{key}={literal}"])
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(key) and "out of range" in msg and spec._interval_text() in msg, msg
    # and the bound itself (closed end) or a hair inside (open end) is accepted by the key
    for bound, is_open in ((spec.lower, spec.lower_open), (spec.upper, spec.upper_open)):
        inside = bound if not is_open else bound + (spec.upper - spec.lower) * 1e-6 * (1 if bound == spec.lower else -1)
        spec.check(key, [inside] if spec.kind == "floats" else inside)


def test_parametric_study_values_lie_inside_the_rotor_ranges():
    base = Scenario().rotor
    for d_mm, kscale in PARAMETRIC_CASES:
        ROTOR_SCHEMA["rotor"]["shaft_radius_m"].check("r", d_mm * 1e-3 / 2)
        ROTOR_SCHEMA["rotor"]["bearing_k_n_per_m"].check("k", base.bearing_k_n_per_m * kscale)


def test_key_type_checks_itself_and_handles_inf_off_bool_and_counts():
    with pytest.raises(ValueError):
        Key("complex")
    with pytest.raises(ValueError):
        Key("float", lower=2.0, upper=1.0)
    with pytest.raises(ValueError):
        Key("str")
    k = Key("float", "m", 0.0, 1.0, lower_open=True)
    with pytest.raises(ScenarioError, match="must be finite"):
        k.check("a.b", math.inf)
    with pytest.raises(ScenarioError, match=r"allowed \(0, 1\] m"):
        k.check("a.b", 0.0)
    assert Key("float", lower=0.0, allow_inf=True).check("a.b", math.inf) == math.inf
    assert Key("float", lower=100.0, upper=1e6, off=0.0).check("a.b", 0) == 0.0
    assert Key("bool").check("a.b", True) is True
    with pytest.raises(ScenarioError, match="true or false"):
        Key("bool").check("a.b", 1)
    with pytest.raises(ScenarioError, match="whole number"):
        Key("int", lower=0, upper=9).check("a.b", 2.5)
    with pytest.raises(ScenarioError, match="entries"):
        Key("floats", lower=0.0, upper=1.0, max_items=2).check("a.b", [0.1, 0.2, 0.3])


def test_too_many_te_harmonics_refused():
    n = ROTOR_SCHEMA["time"]["te_harmonics_m"].max_items
    with pytest.raises(ScenarioError, match=r"time\.te_harmonics_m"):
        load_scenario(None, [f"time.te_harmonics_m=[{', '.join(['1e-6'] * (n + 1))}]",
                             f"time.te_phases_deg=[{', '.join(['0'] * (n + 1))}]"])


@pytest.mark.parametrize("content, needle", [
    (b"\xff\xfe[rotor]\nbearing_k_n_per_m = 3e7\n", "UTF-8"),
    (b"[rotor\nbearing_k_n_per_m = 3e7\n", "not valid TOML"),
    (b"[rotor]\nbearing_k_n_per_m = \n", "not valid TOML"),
])
def test_bad_files_are_one_line_scenario_errors(tmp_path, content, needle):
    f = tmp_path / "bad.toml"
    f.write_bytes(content)
    for loader in (load_scenario, load_absorber_scenario):
        with pytest.raises(ScenarioError, match=needle) as exc:
            loader(f)
        assert "\n" not in str(exc.value) and str(f) in str(exc.value)
    with pytest.raises(ScenarioError, match="directory"):
        load_scenario(tmp_path)


# the issue's bad values, through the command line: exit 2, exactly one stderr line naming the key
ROTOR_BAD = [
    "excitation.te_amplitude_m=0",
    "rotor.bearing_k_n_per_m=1e-300",
    "rotor.youngs_modulus_pa=1e300",
    "rotor.gear_mass_kg=1e300",
    "rotor.shaft_radius_m=1000",
    "time.fs_hz=1e12",
    "time.delay_samples=100000",
    "time.truncate_above_hz=50",
    "piezo.stiffness_n_per_m=1e-300",
    "time.te_harmonics_m=[1e300]",
    "rotor.modal_damping=0",
    "rotor.element_refinement=1e400",
]


def _one_line_exit_2(r, needle):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert needle in lines[0], lines[0]


@pytest.mark.parametrize("override", ROTOR_BAD)
def test_issue_bad_values_exit_2_one_line_naming_the_key(cli, override):
    _one_line_exit_2(cli("modes", "--set", override), override.split("=")[0])


@pytest.mark.parametrize("override", ["absorber.m_kg=1e300", "gear.k0_n_per_m=1e-300", "time.fig5_t_end_s=1e6",
                                      "slowflow.fig6_xi2=[0]", "gear.pinion_teeth=100000",
                                      "operation.pinion_speed_rad_s=1e9"])
def test_absorber_bad_values_exit_2_one_line_naming_the_key(cli, override):
    _one_line_exit_2(cli("absorber", "params", "--set", override), override.split("=")[0])


@pytest.mark.parametrize("content", [b"name = \"x\"\n\xc3\x28 = 1\n", b"[gear\n"])
def test_bad_scenario_files_exit_2_one_line_through_both_clis(cli, tmp_path, content):
    f = tmp_path / "bad.toml"
    f.write_bytes(content)
    _one_line_exit_2(cli("modes", "--scenario", str(f)), str(f))
    _one_line_exit_2(cli("absorber", "params", "--scenario", str(f)), str(f))
    _one_line_exit_2(cli("modes", "--scenario", str(tmp_path)), "directory")


def test_list_keys_text_and_json_show_unit_and_range(cli):
    r = cli("modes", "--list-keys")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.strip().splitlines()
    assert [ln.split(" = ")[0] for ln in lines] == all_keys()
    for ln, key in zip(lines, all_keys()):
        spec = ROTOR_SCHEMA[key.split(".")[0]][key.split(".")[1]]
        assert ln.endswith(f"  [{spec.unit}, {spec.range_text()}]"), ln
    r = cli("modes", "--json", "--list-keys", "--set", "rotor.bearing_k_n_per_m=4e7")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    rows = {row["key"]: row for row in js["keys"]}
    assert list(rows) == all_keys()
    assert rows["rotor.bearing_k_n_per_m"]["value"] == 4e7                  # the scenario's, after --set
    assert rows["rotor.bearing_k_n_per_m"]["unit"] == "N/m"
    for key, row in rows.items():
        if row["kind"] in ("float", "int"):
            assert row["value"] == row["off"] or row["lower"] <= row["value"] <= row["upper"], key
        elif row["kind"] == "str":
            assert row["value"] in row["choices"]
