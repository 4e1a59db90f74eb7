"""The transmission error during a run-up: entered exactly at the instantaneous frequency (tone gains
interpolated on a mesh-frequency grid), not zero-order held (issue 8, part 2)."""
import dataclasses
import math

import numpy as np
import pytest

from avc.engine.arrays import loop_arrays, tone_grid_step_hz, TONE_GRID_TOL
from avc.engine.drive import mesh_drive
from avc.reference import lagrange_grid
from avc.errors import InputError
from plant.discrete import discretize, sinusoid_input_gains, synthetic_plant
from plant.excitation import mesh_excitation
from loop_helpers import loop_plant

FS = 20_000.0


@pytest.fixture(scope="module")
def dp():
    return discretize(synthetic_plant(n_modes=5, f_max_hz=3000.0, seed=0), FS)


@pytest.fixture(scope="module")
def scn():
    from avc.scenario import load_scenario

    return load_scenario()


def _arrays(dp, exc):
    pl = loop_plant(dp)
    dr = mesh_drive(exc)
    base = dr.base_hz if not dr.constant_speed else float(dr.base_hz[0])
    return pl, loop_arrays(pl, ["actuator_disp"], dr.tones, base)


# ---------------------------------------------------------------- the rotor: a 0.001 % ramp is constant speed

@pytest.mark.parametrize("concept", ["c1_force", "c4"])
@pytest.mark.parametrize("fm", [150.0, 800.0])
def test_slow_ramp_gives_the_constant_speed_line_and_force(scn, concept, fm):
    """A ramp of 0.001 % over 0.5 s (150 -> 150.0015 Hz, 800 -> 800.008 Hz) is physically the constant
    speed: uncontrolled line within 0.1 dB, converged force within 1 % (measured: 3.5e-5 dB,
    < 0.003 %). The held TE gave +4.9 dB / +76 % at 150 Hz and -1.5 dB / -16 % at 800 Hz."""
    from avc.studies.fxlms import fxlms_case

    a = fxlms_case(scn, concept, fm, duration_s=0.5)
    b = fxlms_case(scn, concept, fm, duration_s=0.5, mesh_hz_end=fm * 1.00001)
    assert b["mesh_hz_end"] == fm * 1.00001 and not a["diverged"] and not b["diverged"]
    assert abs(b["uncontrolled_db"][0] - a["uncontrolled_db"][0]) < 0.1
    assert abs(b["force_n"][0] / a["force_n"][0] - 1) < 0.01
    # and the loop has converged (the force is the steady one: the same at 0.5 s and 1 s, checked once)
    assert a["attenuation_db"][0] > 40.0 and b["attenuation_db"][0] > 40.0


# ---------------------------------------------------------------- the grid

def test_grid_nodes_are_the_exact_gains_and_a_zero_width_ramp_is_constant_speed(dp):
    """Each grid node holds exactly the constant-speed gains at its frequency, and the run-up path of a
    ramp of 1e-9 Hz interpolates to the constant-speed increments to 1e-9 relative."""
    exc_c = mesh_excitation(FS, 0.02, mesh_hz=300.0, te_amp_m=(10e-6, 3e-6), te_phase_rad=(0.2, -1.1))
    exc_r = mesh_excitation(FS, 0.02, mesh_hz=(300.0, 300.0 + 1e-9), te_amp_m=(10e-6, 3e-6),
                            te_phase_rad=(0.2, -1.1))
    _, a_c = _arrays(dp, exc_c)
    _, a_r = _arrays(dp, exc_r)
    assert a_c.tone_grid.shape[1] == 0 and a_r.tone_grid.shape[1] == 4
    for t in range(2):
        g = lagrange_grid(a_r.tone_grid[t], a_r.grid_u0 + 123 * a_r.grid_du)
        assert np.max(np.abs(g - a_c.tone[t])) <= 1e-9 * np.max(np.abs(a_c.tone[t]))
    # node 1 is f_lo = 300 Hz exactly
    assert np.array_equal(a_r.tone_grid[:, 1], a_c.tone)


def test_gain_interpolation_error_is_below_the_stated_bound(scn):
    """Random frequencies of a wide ramp (100 -> 3000 Hz mesh, tones 1..3), the 75-mode c4 rotor
    (modes up to 346 kHz): the interpolated gains differ from sinusoid_input_gains by less than
    (3/128)(2 pi h step T)^4 T^2/2 (row 0) and ... T/sqrt(1 - zeta^2) (row 1) per unit modal force
    (+ 1e-12 relative rounding); with a 10x coarser grid the bound (1e4 x larger) still holds and is
    not vacuous (the error reaches > 1 % of it). The TE -> housing tone response from the interpolated
    gains of tone 3 equals the exact one to 1e-8."""
    from avc.engine.rotor import rotor_loop

    rl = rotor_loop(scn, "c4", 300.0, 0.01)
    dp4, pl = rl.discrete, rl.plant
    T = 1.0 / FS
    kq = np.where(dp4.zeta < 1.0, 1.0 / np.sqrt(np.maximum(1.0 - dp4.zeta ** 2, 1e-300)), 1.0)
    rng = np.random.default_rng(11)
    f_lo, f_hi = 100.0, 3000.0
    for h in (1, 2, 3):
        for coarse in (1.0, 10.0):
            step = coarse * tone_grid_step_hz(FS, 3.0)
            n_grid = int(math.ceil((f_hi - f_lo) / step)) + 3
            table = np.array([sinusoid_input_gains(dp4, h * 2 * np.pi * (f_lo + (k - 1) * step))
                              for k in range(n_grid)])              # (n_grid, 2, n_modes)
            c = (3.0 / 128.0) * (2.0 * np.pi * h * step * T) ** 4
            bq, bqd = c * T * T / 2.0, c * T * kq
            worst = 0.0
            for f in rng.uniform(f_lo, f_hi, 200):
                u = 1.0 + (f - f_lo) / step
                eq, eqd = sinusoid_input_gains(dp4, h * 2 * np.pi * f)
                gi = lagrange_grid(table, u)
                dq, dqd = np.abs(gi[0] - eq), np.abs(gi[1] - eqd)
                assert np.all(dq <= bq + 1e-12 * np.abs(eq)) and np.all(dqd <= bqd + 1e-12 * np.abs(eqd))
                worst = max(worst, float(np.max(dq / bq)), float(np.max(dqd / bqd)))
            if coarse > 1.0:
                assert worst > 0.01
    step = tone_grid_step_hz(FS, 3.0)
    n_grid = int(math.ceil((f_hi - f_lo) / step)) + 3
    k_te = pl.index_in("te")
    table = np.array([pl.tone_gains(3 * 2 * np.pi * (f_lo + (k - 1) * step), k_te) for k in range(n_grid)])

    def housing(g, nu):
        z = np.exp(1j * nu / FS)
        a11, a12, a21, a22 = pl.a
        det = (z - a11) * (z - a22) - a12 * a21
        q = ((z - a22) * g[:, 0] + a12 * g[:, 1]) / det
        qd = (a21 * g[:, 0] + (z - a11) * g[:, 1]) / det
        return np.sum(pl.c[0, 0] * q + pl.c[0, 1] * qd) + pl.d[0, k_te]

    for f in rng.uniform(f_lo, f_hi, 50):
        u, nu = 1.0 + (f - f_lo) / step, 3 * 2 * np.pi * f
        y_exact = housing(pl.tone_gains(nu, k_te), nu)
        assert abs(housing(lagrange_grid(table, u), nu) / y_exact - 1) < 1e-8
    # the stated relative bound at the default step: (3/128)(2 pi h_max step T)^4 = TONE_GRID_TOL
    assert abs((3 / 128) * (2 * np.pi * 3 * step / FS) ** 4 / TONE_GRID_TOL - 1) < 1e-12


def test_runup_grid_covers_the_ramp_with_the_stated_step(dp):
    """250 -> 350 Hz: nodes from f_lo - step to f_hi + step, step <= the bound's, the grid position
    u(n) = u0 + n du lands on the instantaneous mesh frequency, and the table is 8 * 4 n_te n_grid n_blocks
    bytes, independent of the run length."""
    sizes = []
    for dur in (0.05, 0.5):
        exc = mesh_excitation(FS, dur, mesh_hz=(250.0, 350.0), te_amp_m=(10e-6, 2e-6))
        pl, arr = _arrays(dp, exc)
        ng = arr.tone_grid.shape[1]
        f_lo, f_hi = exc.mesh_hz[0], exc.mesh_hz[-1]
        step = (f_hi - f_lo) / (ng - 3)
        assert step <= tone_grid_step_hz(FS, 2.0) * (1 + 1e-12) and (ng - 4) * step < f_hi - f_lo
        n = np.arange(exc.n_samples)
        assert arr.grid_u0 == 1.0 and np.max(np.abs(f_lo + (arr.grid_u0 + n * arr.grid_du - 1.0) * step
                                                    - exc.mesh_hz)) < 1e-9
        assert arr.tone_grid.nbytes == 8 * 4 * 2 * ng * pl.n_blocks and np.all(arr.bd[0] == 0.0)
        sizes.append(arr.tone_grid.nbytes)
    assert sizes[0] == sizes[1]


def test_nonlinear_speed_profile_is_refused(dp):
    exc = mesh_excitation(FS, 0.01, mesh_hz=(250.0, 260.0))
    bent = dataclasses.replace(exc, mesh_hz=exc.mesh_hz + 1e-3 * np.sin(np.arange(exc.n_samples)))
    with pytest.raises(InputError, match="ramp linearly"):
        _arrays(dp, bent)
