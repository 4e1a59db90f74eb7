"""The transmission error during a run-up: entered exactly at the instantaneous frequency (tone gains
interpolated on a mesh-frequency grid), not zero-order held (issue 8, part 2)."""
import dataclasses
import math

import numpy as np
import pytest

from avc import closedloop as CL
from avc.errors import InputError
from plant.discrete import discretize, sinusoid_input_gains, synthetic_plant
from plant.excitation import mesh_excitation

FS = 20_000.0


@pytest.fixture(scope="module")
def dp():
    return discretize(synthetic_plant(n_modes=5, f_max_hz=3000.0, seed=0), FS)


@pytest.fixture(scope="module")
def scn():
    from avc.scenario import load_scenario

    return load_scenario()


def _old_constant_speed_layout(lp, dp, exc):
    """The constant-speed (P, dsc) as built before the run-up TE existed (an independent copy)."""
    wm = 2 * np.pi * float(exc.mesh_hz[0])
    rows = [lp.P[:6], np.zeros((1, lp.P.shape[1])), lp.P[7:11]]
    for h, a, ph in zip(exc.harmonics, exc.te_amp_m, exc.te_phase_rad):
        gq, gqd = sinusoid_input_gains(dp, h * wm)
        E = a * np.exp(1j * ph) * lp.P[6]
        rows.append(np.vstack([(gq * E).real, (gq * E).imag, (gqd * E).real, (gqd * E).imag]))
    dsc = np.concatenate([lp.dsc[:4], [float(len(exc.harmonics))], np.asarray(exc.harmonics, dtype=float)])
    return np.ascontiguousarray(np.vstack(rows)), dsc


def _open_loop(P, dsc, exc, kernel=CL._closed_loop_kernel):
    N = exc.n_samples
    phase = np.ascontiguousarray(exc.teeth * exc.shaft_phase_rad)
    ip = np.array([-1, 1, 0, 0, 0, N, N // 2, 1, 50, 1, 1], dtype=np.int64)
    fp = np.array([0.0, 0.0, 1.0, 0.0, math.inf, math.inf, math.inf])
    return kernel(P, dsc, np.ascontiguousarray(exc.te_m), phase, np.ones(1), np.zeros(1), np.zeros(1),
                  np.zeros(1), np.zeros(1), np.zeros((1, 0)), np.zeros(0), np.zeros(0), ip, fp)


# ---------------------------------------------------------------- the rotor: a 0.001 % ramp is constant speed

@pytest.mark.parametrize("concept", ["c1_force", "c4"])
@pytest.mark.parametrize("fm", [150.0, 800.0])
def test_slow_ramp_gives_the_constant_speed_line_and_force(scn, concept, fm):
    """A ramp of 0.001 % over 0.5 s (150 -> 150.0015 Hz, 800 -> 800.008 Hz) is physically the constant
    speed: uncontrolled line within 0.1 dB, converged force within 1 % (measured: 3.5e-5 dB,
    < 0.003 %). The held TE gave +4.9 dB / +76 % at 150 Hz and -1.5 dB / -16 % at 800 Hz."""
    from avc.cli_fxlms import fxlms_case

    a = fxlms_case(scn, concept, fm, duration_s=0.5)
    b = fxlms_case(scn, concept, fm, duration_s=0.5, mesh_hz_end=fm * 1.00001)
    assert b["mesh_hz_end"] == fm * 1.00001 and not a["diverged"] and not b["diverged"]
    assert abs(b["uncontrolled_db"][0] - a["uncontrolled_db"][0]) < 0.1
    assert abs(b["force_n"][0] / a["force_n"][0] - 1) < 0.01
    # and the loop has converged (the force is the steady one: the same at 0.5 s and 1 s, checked once)
    assert a["attenuation_db"][0] > 40.0 and b["attenuation_db"][0] > 40.0


# ---------------------------------------------------------------- zero-width ramp == constant speed

def test_zero_width_ramp_increments_equal_the_constant_speed_ones(dp):
    """The run-up layout of a constant-speed excitation: the grid position is node 1 exactly, whose
    rows are the constant-speed rows bit for bit, and the cubic weights there are (0, 1, 0, 0): the
    open-loop response equals the constant-speed one (reference: exactly; kernel: 1e-14, fastmath)."""
    exc = mesh_excitation(FS, 0.02, mesh_hz=420.0, te_amp_m=(10e-6, 3e-6), te_phase_rad=(0.3, -1.2))
    lp = CL.loop_plant(dp)
    Pc, dc = CL.exact_te_plant(lp, dp, exc)
    Pr, dr = CL.exact_te_plant(lp, dp, exc, runup=True)
    nte, ng = 2, int(dr[7])
    assert np.array_equal(dr[:7], dc) and dr[8] == 1.0 and dr[9] == 0.0 and ng == 4
    rows = Pr[11:].reshape(nte, ng, 4, -1)
    for h in range(nte):
        inc = CL.lagrange_grid(rows[h], dr[8] + 1234 * dr[9])   # the gains the loop uses at sample 1234
        assert np.array_equal(inc, Pc[11 + 4 * h:15 + 4 * h])
    slow_c = _open_loop(Pc, dc, exc, CL.closed_loop_reference)
    slow_r = _open_loop(Pr, dr, exc, CL.closed_loop_reference)
    fast_c = _open_loop(Pc, dc, exc)
    fast_r = _open_loop(Pr, dr, exc)
    for k in (1, 4, 11):           # e_dec, tail_e, tail_y
        assert np.array_equal(slow_c[k], slow_r[k])
        scale = np.max(np.abs(fast_c[k]))
        assert scale > 0 and np.max(np.abs(fast_r[k] - fast_c[k])) <= 1e-14 * scale


def test_constant_speed_path_builds_the_old_arrays_and_runs_identically(scn):
    """Constant speed is untouched: exact_te_plant gives the old layout bit for bit, and a full
    run_closed_loop equals (array_equal, every history) the run fed the independently built old arrays."""
    from avc.cli_fxlms import _setup
    from controllers.fxlms import FxLMSConfig

    _, dp4, exc, _ = _setup(scn, "c4", 300.0, 0.15, None)
    lp = CL.loop_plant(dp4)
    P, dsc = CL.exact_te_plant(lp, dp4, exc)
    P0, dsc0 = _old_constant_speed_layout(lp, dp4, exc)
    assert np.array_equal(P, P0) and np.array_equal(dsc, dsc0)

    def old_layout_kernel(P_, dsc_, *rest):
        return CL._closed_loop_kernel(P0, dsc0, *rest)

    cfg = FxLMSConfig(harmonics=(1,))
    r_new = CL.run_closed_loop(dp4, exc, cfg, snr_err_db=40.0, seed=2)
    r_old = CL.run_closed_loop(dp4, exc, cfg, snr_err_db=40.0, seed=2, kernel=old_layout_kernel)
    assert r_new.metrics() == r_old.metrics()
    for k, v in r_new.histories().items():
        assert np.array_equal(v, r_old.histories()[k]), k


# ---------------------------------------------------------------- interpolation error vs the bound

def test_gain_interpolation_error_is_below_the_stated_bound(scn):
    """Random frequencies of a wide ramp (100 -> 3000 Hz mesh, tones 1..3), the 75-mode c4 rotor
    (modes up to 346 kHz): the interpolated gains differ from sinusoid_input_gains by less than
    te_gain_error_bound (+ 1e-12 relative rounding of the closed form) per mode; with a 10x coarser
    grid the bound (1e4 x larger) still holds and is not vacuous (the error reaches > 1 % of it)."""
    from avc.cli_fxlms import _setup

    _, dp4, _, _ = _setup(scn, "c4", 300.0, 0.01, None)
    rng = np.random.default_rng(11)
    f_lo, f_hi = 100.0, 3000.0
    for h in (1, 2, 3):
        for coarse in (1.0, 10.0):
            step = coarse * CL.te_gain_step_hz(FS, 3.0)
            n_grid = int(math.ceil((f_hi - f_lo) / step)) + 3
            gq, gqd = CL.te_gain_table(dp4, [h], f_lo, step, n_grid)
            bq, bqd = CL.te_gain_error_bound(dp4, h, step)
            worst = 0.0
            for f in rng.uniform(f_lo, f_hi, 200):
                u = 1.0 + (f - f_lo) / step
                eq, eqd = sinusoid_input_gains(dp4, h * 2 * np.pi * f)
                dq = np.abs(CL.lagrange_grid(gq[0], u) - eq)
                dqd = np.abs(CL.lagrange_grid(gqd[0], u) - eqd)
                assert np.all(dq <= bq + 1e-12 * np.abs(eq)) and np.all(dqd <= bqd + 1e-12 * np.abs(eqd))
                worst = max(worst, float(np.max(dq / bq)), float(np.max(dqd / bqd)))
            if coarse > 1.0:
                assert worst > 0.01
    # what matters: the TE -> housing tone response from the interpolated gains (default step, tone 3)
    lp = CL.loop_plant(dp4)
    step = CL.te_gain_step_hz(FS, 3.0)
    n_grid = int(math.ceil((f_hi - f_lo) / step)) + 3
    gq, gqd = CL.te_gain_table(dp4, [3], f_lo, step, n_grid)

    def housing(g_q, g_qd, nu):
        z = np.exp(1j * nu / FS)
        det = (z - dp4.a11) * (z - dp4.a22) - dp4.a12 * dp4.a21
        q = ((z - dp4.a22) * g_q + dp4.a12 * g_qd) / det
        qd = (dp4.a21 * g_q + (z - dp4.a11) * g_qd) / det
        return np.sum((lp.P[8] * q + lp.P[9] * qd) * lp.P[6]) + lp.dsc[0]

    for f in rng.uniform(f_lo, f_hi, 50):
        u, nu = 1.0 + (f - f_lo) / step, 3 * 2 * np.pi * f
        y_exact = housing(*sinusoid_input_gains(dp4, nu), nu)
        assert abs(housing(CL.lagrange_grid(gq[0], u), CL.lagrange_grid(gqd[0], u), nu) / y_exact - 1) < 1e-8
    # the stated relative bound at the default step: (3/128)(2 pi h_max step T)^4 = TE_GAIN_TOL
    step = CL.te_gain_step_hz(FS, 3.0)
    assert abs((3 / 128) * (2 * np.pi * 3 * step / FS) ** 4 / CL.TE_GAIN_TOL - 1) < 1e-12


def test_runup_grid_covers_the_ramp_with_the_stated_step(dp):
    """exact_te_plant for 250 -> 350 Hz: nodes from f_lo - step to f_hi + step, step <= the bound's,
    the grid position u(n) = u0 + n du lands on the instantaneous mesh frequency, and P's size is
    8 (11 + 4 n_te n_grid) n_modes bytes, independent of the run length."""
    for dur in (0.05, 0.5):
        exc = mesh_excitation(FS, dur, mesh_hz=(250.0, 350.0), te_amp_m=(10e-6, 2e-6))
        P, dsc = CL.exact_te_plant(CL.loop_plant(dp), dp, exc)
        ng, u0, du = int(dsc[7]), dsc[8], dsc[9]
        f_lo, f_hi = exc.mesh_hz[0], exc.mesh_hz[-1]      # (the last sample is one step short of 350 Hz)
        step = (f_hi - f_lo) / (ng - 3)
        assert step <= CL.te_gain_step_hz(FS, 2.0) * (1 + 1e-12) and (ng - 4) * step < f_hi - f_lo
        n = np.arange(exc.n_samples)
        assert u0 == 1.0 and np.max(np.abs(f_lo + (u0 + n * du - 1.0) * step - exc.mesh_hz)) < 1e-9
        assert P.nbytes == 8 * (11 + 4 * 2 * ng) * dp.n_modes and np.all(P[6] == 0.0)


def test_nonlinear_speed_profile_is_refused(dp):
    exc = mesh_excitation(FS, 0.01, mesh_hz=(250.0, 260.0))
    bent = dataclasses.replace(exc, mesh_hz=exc.mesh_hz + 1e-3 * np.sin(np.arange(exc.n_samples)))
    with pytest.raises(InputError, match="mesh_hz"):
        CL.exact_te_plant(CL.loop_plant(dp), dp, bent)


# ---------------------------------------------------------------- kernel == reference in a run-up

@pytest.mark.parametrize("form,shmode", [(0, 1), (1, 0), (-1, 0)])
def test_kernel_equals_python_reference_with_runup_exact_te(dp, form, shmode):
    """Kernel vs plain-Python reference, a run-up 300 -> 900 Hz in 12 ms with two TE tones (grid
    interpolation active, the grid position crossing several nodes), 1e-12."""
    rng = np.random.default_rng(5)
    exc = mesh_excitation(FS, 0.012, mesh_hz=(300.0, 900.0), te_amp_m=(10e-6, 3e-6), te_phase_rad=(0.2, -1.1))
    lp = CL.loop_plant(dp)
    P, dsc = CL.exact_te_plant(lp, dp, exc)
    assert int(dsc[7]) > 10
    n = exc.n_samples
    nh, M, L = 2, 6, 5
    g = rng.standard_normal(nh) + 1j * rng.standard_normal(nh)
    m1 = 0.1 * rng.standard_normal((1 if form == 0 else 2 * nh, n))
    m2 = 0.5 * rng.standard_normal(n)
    shat0 = 0.1 * rng.standard_normal(M)
    w0 = 0.01 * rng.standard_normal(L if form == 0 else 2 * nh)
    ip = np.array([form, L, 0, shmode, 0, 60, 200, 7, 11, 2, M], dtype=np.int64)
    fp = np.array([1e-3, 0.02, 1e-3, 0.05, 40.0, 1e12, 1e12])
    args = (P, dsc, exc.te_m, np.ascontiguousarray(exc.teeth * exc.shaft_phase_rad), np.array([1.0, 2.0]),
            g.real.copy(), g.imag.copy(), shat0, w0, m1, m2, np.zeros(0), ip, fp)
    fast = CL._closed_loop_kernel(*args)
    slow = CL.closed_loop_reference(*args)
    for a, b in zip(fast, slow):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert a.shape == b.shape
        assert np.max(np.abs(a - b), initial=0.0) <= 1e-12 * max(1.0, np.max(np.abs(b), initial=0.0))
