"""What sets the housing level (issue 8 part 4, gear_rotor.md §5): the shaft-length difference.

The mesh force pair is equal and opposite and the 1-DOF housing sees only the net bearing force, so
with equal shaft lengths the TE -> housing response falls to round-off, while ratios of concepts
(the 3/4 cross-point, F_c1_force / F_c4) are set by the actuated (driven) shaft and do not move.
"""
import json

import numpy as np
import pytest

from avc.studies.frequency import band_summary, concept_study, housing_level_origin, with_rotor


@pytest.fixture(scope="module")
def both(baseline):
    base = concept_study(baseline)
    eq = concept_study(with_rotor(baseline, driving_shaft_length_m=baseline.rotor.driven_shaft_length_m))
    return base, eq


def test_equal_lengths_put_the_housing_response_at_round_off(both):
    base, eq = both
    drop = 20 * np.log10(np.abs(base.housing_accel_te["baseline"]) / np.abs(eq.housing_accel_te["baseline"]))
    assert drop.min() >= 150.0, drop.min()      # issue 8: >= 150 dB below the baseline at every frequency
    # and the baseline itself is a real level (the 3 mm difference): above -90 dB re 1 m/s^2 in the band
    assert np.all(20 * np.log10(np.abs(base.housing_accel_te["baseline"])) > -90)


def test_ratios_of_concepts_do_not_depend_on_the_length_difference(both):
    base, eq = both
    assert eq.crosspoint_hz == pytest.approx(base.crosspoint_hz, rel=0.01)
    r0 = base.force_n("c1_force") / base.force_n("c4")
    r1 = eq.force_n("c1_force") / eq.force_n("c4")
    assert np.max(np.abs(r1 / r0 - 1)) < 0.01
    m0 = band_summary(base)["median_db_c1_force_minus_c4"]
    m1 = band_summary(eq)["median_db_c1_force_minus_c4"]
    assert abs(10 ** ((m1 - m0) / 20) - 1) < 0.01
    # while every absolute force moves by the same >= 150 dB as the housing response
    for c in ("c1_force", "c3", "c4"):
        assert np.min(20 * np.log10(base.force_n(c) / eq.force_n(c))) >= 150.0


def test_housing_level_origin_reports_the_counterfactual(baseline, both):
    base, _ = both
    hl = housing_level_origin(baseline, base)
    assert hl["equal_lengths_housing_drop_db_min"] >= 150.0
    assert hl["equal_lengths_crosspoint_hz"] == pytest.approx(hl["crosspoint_hz"], rel=0.01)
    assert (hl["driving_shaft_length_m"], hl["driven_shaft_length_m"]) == (0.213, 0.216)


def test_concepts_cli_reports_it(cli):
    r = cli("concepts", "--json", "--points", "181")
    assert r.returncode == 0, r.stderr
    hl = json.loads(r.stdout)["housing_level"]
    assert hl["equal_lengths_housing_drop_db_min"] >= 150.0 and "length difference" in hl["set_by"]
    t = cli("concepts", "--points", "181")
    assert "3 mm length difference" in t.stdout
