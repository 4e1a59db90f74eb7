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
