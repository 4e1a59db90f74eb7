"""Mode truncation keeps at least two modes (issue 10: ``time.truncate_above_hz`` that keeps fewer
than two modes is refused). The scenario bounds the cutoff below (0 = off, else >= 100 Hz); the
plant-dependent part of the check lives in plant.discrete.discretize, where the modes are known."""
import numpy as np
import pytest

from plant.discrete import discretize
from plant.rotor import modal_plant


@pytest.fixture(scope="module")
def plant(baseline):
    return modal_plant(baseline.rotor, "c4")


def test_cutoff_keeping_one_mode_is_refused_two_accepted(plant):
    f = np.sort(plant.omega_rad_s) / (2 * np.pi)
    assert f[1] > f[0] and f[2] > f[1]
    with pytest.raises(ValueError, match="fewer than 2") as exc:
        discretize(plant, 20000.0, cutoff_hz=0.5 * (f[0] + f[1]))
    assert f"{f[1]:.4g}" in str(exc.value)                      # says what the cutoff must exceed
    dp = discretize(plant, 20000.0, cutoff_hz=0.5 * (f[1] + f[2]))
    assert dp.n_modes == 2 and dp.n_dropped == plant.n_modes - 2


def test_scenario_lower_bound_keeps_two_modes_on_the_baseline(baseline, plant):
    from avc.scenario import ROTOR_SCHEMA

    lo = ROTOR_SCHEMA["time"]["truncate_above_hz"].lower
    assert discretize(plant, baseline.time.fs_hz, cutoff_hz=lo).n_modes >= 2
