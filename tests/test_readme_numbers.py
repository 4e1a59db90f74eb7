"""Every physical number the README quotes is computed here and compared (issue 22, item 10).

The numbers are read out of README.md's text, so a README edited without the physics (or physics
changed without the README) fails here. Timings are not checked: they belong to benchmarks/.
"""
import re
from pathlib import Path

import numpy as np
import pytest

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _one(pattern):
    found = re.findall(pattern, README.replace("\n", " "))
    assert len(found) == 1, f"the README should state {pattern!r} once, found {found}"
    return found[0]


@pytest.fixture(scope="module")
def housing_level(baseline):
    from avc.studies.frequency import concept_study, housing_level_origin, with_rotor

    base = concept_study(baseline)
    eq = concept_study(with_rotor(baseline, driving_shaft_length_m=baseline.rotor.driven_shaft_length_m))
    return base, eq, housing_level_origin(baseline, base)


def test_what_sets_the_housing_level(baseline, housing_level):
    base, eq, hl = housing_level
    drop_db = float(_one(r"falls to round-off \((\d+) dB or more below"))
    assert hl["equal_lengths_housing_drop_db_min"] >= drop_db
    short_mm, long_mm = (float(x) for x in _one(r"the (\d+)/(\d+) mm length difference"))
    assert (baseline.rotor.driving_shaft_length_m, baseline.rotor.driven_shaft_length_m) == \
        pytest.approx((short_mm / 1e3, long_mm / 1e3), abs=1e-12)
    f0, f1 = (float(x) for x in _one(r"cross-point moves from ([\d.]+) to ([\d.]+) Hz"))
    assert round(hl["crosspoint_hz"], 1) == f0 and round(hl["equal_lengths_crosspoint_hz"], 1) == f1
    pct = float(_one(r"F_c1_force/F_c4 by less than ([\d.]+) %"))
    r0 = base.force_n("c1_force") / base.force_n("c4")
    r1 = eq.force_n("c1_force") / eq.force_n("c4")
    assert 100 * np.max(np.abs(r1 / r0 - 1)) < pct


def test_time_domain_piezo_voltage_above_eq16(baseline):
    """The range of the time-domain stack voltage over Eq. 16's, concepts 3 and 4 at the compare's
    mesh frequencies (its fixed four and the absorber's tuning point), rounded to whole dB."""
    from avc.studies.compare import DEFAULT_ABSORBER_TARGET, DEFAULT_MESH_HZ, compare_mesh_hz
    from avc.studies.fxlms import fxlms_case

    lo, hi = (float(x) for x in _one(r"is (\d+)-(\d+) dB above Eq\. 16's at the compare's mesh frequencies"))
    mesh, _ = compare_mesh_hz(baseline, DEFAULT_MESH_HZ, DEFAULT_ABSORBER_TARGET)
    ratios = [fxlms_case(baseline, c, f, duration_s=2.0)["td_vs_fd_db"][0] for c in ("c3", "c4") for f in mesh]
    assert (round(min(ratios)), round(max(ratios))) == (lo, hi), ratios
