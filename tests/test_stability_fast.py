"""controllers/stability.py (mu_max of the narrowband loop from the unit-circle crossing condition) and
the closed-form phasor bound, against the dense closed-loop matrix and the former bisections
(avc/reference.py). Tolerances are stated per test."""
import math

import numpy as np
import pytest

from avc.engine.bounds import exact_mu_max
from avc.engine.paths import notch_loop_matrix, siso_arrays
from loop_helpers import arrays, bound, gain_arrays, sec
from avc.errors import InputError
from controllers import stability as ST
from controllers.fxlms import FxLMSConfig, SecondaryPathModel, phasor_a_max, phasor_root_radius
from plant.discrete import discretize, synthetic_plant
from avc.reference import exact_mu_max_dense, phasor_a_max_bisect, spectral_radius

FS = 20_000.0


@pytest.fixture(scope="module")
def rotor_plants():
    from avc.scenario import load_scenario
    from plant.rotor import modal_plant

    scn = load_scenario()
    return {c: discretize(modal_plant(scn.rotor, c, "single"), FS) for c in ("c1_force", "c3", "c4")}


@pytest.fixture(scope="module")
def small_plant():
    return discretize(synthetic_plant(n_modes=5, f_max_hz=3000.0, seed=0), FS)


def _case(dp, mesh_hz, n_harm, delay, phase_deg, gain=1.0):
    harm = np.arange(1, n_harm + 1)
    om = 2 * np.pi * harm * mesh_hz / FS
    s = sec(dp, harm * mesh_hz, delay)
    return om, gain * s * np.exp(-1j * np.deg2rad(phase_deg))


def _rho(lp, om, sh, mu, delay):
    return spectral_radius(notch_loop_matrix(lp, om, sh, mu, delay))


def _check_exact_and_old(dp, mesh_hz, n_harm, delay, phase_deg, gain=1.0):
    """mu_max: the dense loop is stable at mu_max (1 - 1e-6) and unstable at mu_max (1 + 1e-6), and the
    former bisection (converged from below to 0.1 %) lies in [mu_max/1.001, mu_max]."""
    lp = arrays(dp)
    om, sh = _case(dp, mesh_hz, n_harm, delay, phase_deg, gain)
    b = ST.narrowband_bound(*siso_arrays(lp), delay, om, sh)
    assert b.reason == "crossing" and 0 < b.mu_max < math.inf
    assert _rho(lp, om, sh, b.mu_max * (1 - 1e-6), delay) < 1.0 < _rho(lp, om, sh, b.mu_max * (1 + 1e-6), delay)
    old = exact_mu_max_dense(lp, om, sh, delay, mu_guess=1.0 / np.max(np.abs(sh)) ** 2)
    assert old * (1 - 1e-9) <= b.mu_max <= old * 1.001 * (1 + 1e-9)
    # the wired-in avc function gives the same number
    assert exact_mu_max(lp, om, sh, delay) == b.mu_max
    return b


@pytest.mark.parametrize("concept", ["c1_force", "c3", "c4"])
@pytest.mark.parametrize("mesh_hz", [150.0, 300.0, 500.0, 800.0])
def test_rotor_compare_cases_exact(rotor_plants, concept, mesh_hz):
    """The compare cases (1 harmonic, delay 1, exact model) on the 75-mode rotor."""
    _check_exact_and_old(rotor_plants[concept], mesh_hz, 1, 1, 0.0)


@pytest.mark.parametrize("concept,mesh_hz,n_harm,delay,phase_deg", [
    ("c1_force", 300.0, 3, 1, 0.0), ("c3", 150.0, 3, 3, 60.0), ("c4", 500.0, 1, 3, -60.0),
    ("c3", 800.0, 3, 1, -60.0), ("c1_force", 150.0, 1, 3, 60.0), ("c4", 300.0, 3, 3, 0.0)])
def test_rotor_harmonics_delay_phase_error(rotor_plants, concept, mesh_hz, n_harm, delay, phase_deg):
    """3 harmonics, delay 3, a +-60 deg model phase error (the same on every harmonic)."""
    _check_exact_and_old(rotor_plants[concept], mesh_hz, n_harm, delay, phase_deg)


@pytest.mark.parametrize("mesh_hz,n_harm,delay,phase_deg,gain", [
    (150.0, 1, 1, 0.0, 1.0), (300.0, 3, 1, 60.0, 0.5), (500.0, 3, 3, -60.0, 2.0), (800.0, 1, 3, 30.0, 1.0)])
def test_small_synthetic_plant(small_plant, mesh_hz, n_harm, delay, phase_deg, gain):
    _check_exact_and_old(small_plant, mesh_hz, n_harm, delay, phase_deg, gain)


@pytest.mark.parametrize("phase_deg", [91.0, 120.0, -95.0, 179.0])
def test_phase_error_beyond_90_deg_gives_zero(rotor_plants, small_plant, phase_deg):
    """|phi| > 90 deg on the first harmonic: the notch branch moves outward, mu_max = 0; the dense loop
    is unstable at small mu, and the former bisection also gives 0."""
    for dp in (rotor_plants["c3"], small_plant):
        lp = arrays(dp)
        om, sh = _case(dp, 300.0, 1, 1, phase_deg)
        b = ST.narrowband_bound(*siso_arrays(lp), 1, om, sh)
        assert b.mu_max == 0.0 and b.reason.startswith("notch branch outward") and b.branch_rates[0] < 0
        assert exact_mu_max(lp, om, sh, 1) == 0.0
        mu0 = 1e-3 / abs(sh[0]) ** 2
        assert _rho(lp, om, sh, mu0, 1) > 1.0
    assert exact_mu_max_dense(arrays(small_plant), om, sh, 1) == 0.0


def test_notch_branch_rate_against_dense_eigenvalues(rotor_plants):
    """The inward speed of the notch root per unit mu: Re(S conj(Shat))/2 for one harmonic (the real
    form adapts at half the phasor rate; 1e-9 relative), and (1 - |z_h|)/mu of the dense matrix's root
    next to e^{j w_h} at a small mu (1e-3 relative), for three harmonics. The small mu is 1e-5 mu_max:
    there the first-order rate holds to ~1e-6 and the dense eigenvalue's round-off (1 - |z| ~ 1e-9 of a
    matrix of norm ~2) stays near 1e-5; at 1e-7 mu_max the round-off alone reached 1.2e-3 on an AMD EPYC
    (OpenBLAS Haswell kernels) where another CPU had passed."""
    dp = rotor_plants["c4"]
    lp = arrays(dp)
    om, sh = _case(dp, 300.0, 1, 1, 40.0)
    s = sec(dp, [300.0], 1)[0]
    b = ST.narrowband_bound(*siso_arrays(lp), 1, om, sh)
    assert b.branch_rates[0] == pytest.approx(0.5 * np.real(s * np.conj(sh[0])), rel=1e-9)
    om, sh = _case(dp, 300.0, 3, 2, 20.0)
    b = ST.narrowband_bound(*siso_arrays(lp), 2, om, sh)
    for h in range(3):
        mu = 1e-5 * b.mu_max
        ev = np.linalg.eigvals(notch_loop_matrix(lp, om, sh, mu, 2))
        z = ev[np.argmin(np.abs(ev - np.exp(1j * om[h])))]
        assert (1 - abs(z)) / mu == pytest.approx(b.branch_rates[h], rel=1e-3)


def test_secondary_path_sections_equal_dense_state_space(rotor_plants):
    """H(e^{j theta}) from the second-order sections == C (zI - A)^{-1} B + d from the dense discrete
    state-space matrices, to 1e-9 relative, at 7 angles (the error output and actuator input of the
    loop; modes the loop does not see or drive contribute nothing)."""
    dp = rotor_plants["c3"]
    lp = arrays(dp)
    A, B, C, D = dp.state_space_matrices("acc")
    th = np.array([1e-3, 0.01, 0.0942, 0.3, 1.0, 2.5, 3.1])
    b1, b0, t, d = ST.modal_coefficients(*siso_arrays(lp)[:9])
    h = ST.secondary_path_h(th, b1, b0, t, d, float(lp.deu[0, 0]))
    for k, tk in enumerate(th):
        z = np.exp(1j * tk)
        ref = C[0] @ np.linalg.solve(z * np.eye(A.shape[0]) - A, B[:, 1]) \
            + D[0, 1]
        assert abs(h[k] - ref) <= 1e-9 * abs(ref)


@pytest.mark.parametrize("concept", ["c1_force", "c3", "c4"])
def test_grid_is_fine_enough(rotor_plants, concept):
    """The default grid (c = 0.15) finds the same first crossing as a 15x finer one (c = 0.01), to 1e-10,
    over 12 random cases (frequency, harmonics 1-4, delay 1-5, phase errors within +-89 deg, gains)."""
    dp = rotor_plants[concept]
    lp = arrays(dp)
    rng = np.random.default_rng(7)
    for _ in range(12):
        nh, D = int(rng.integers(1, 5)), int(rng.integers(1, 6))
        f = rng.uniform(40.0, 2400.0)
        om, sh = _case(dp, f, nh, D, 0.0)
        sh = sh * np.exp(-1j * np.deg2rad(rng.uniform(-89, 89, nh))) * rng.uniform(0.3, 3.0, nh)
        a = ST.narrowband_bound(*siso_arrays(lp), D, om, sh)
        b = ST.narrowband_bound(*siso_arrays(lp), D, om, sh, grid_factor=0.01)
        assert a.mu_max == pytest.approx(b.mu_max, rel=1e-10)


def test_dips_find_two_zeros_between_grid_points():
    """Two zeros closer than the grid spacing (f = (x - 0.5)^2 - 1e-4 on a grid of step 0.1): the
    parabola through the three samples around the dip crosses zero, so the dip is flagged."""
    x = np.linspace(0.0, 1.0, 11) + 0.03
    f = (x - 0.5) ** 2 - 1e-4
    assert np.all(f > 0)
    assert list(ST._dips(x, f)) == [5]
    assert list(ST._dips(x, f + 0.02)) == []          # a dip that does not reach zero: not flagged


def test_coarse_grid_with_dip_refinement(small_plant):
    """With the coarsest allowed grid (c = 0.5) the answer still passes the dense +-1e-6 check."""
    lp = arrays(small_plant)
    om, sh = _case(small_plant, 300.0, 3, 1, 60.0, 0.5)
    b = ST.narrowband_bound(*siso_arrays(lp), 1, om, sh, grid_factor=0.5)
    assert _rho(lp, om, sh, b.mu_max * (1 - 1e-6), 1) < 1.0 < _rho(lp, om, sh, b.mu_max * (1 + 1e-6), 1)


def test_pure_delay_plant_matches_dense():
    """No modes, S = z^{-D} (d_f = 1): the exact bound passes the dense +-1e-6 check (D = 10, w = 0.05)."""
    lp = gain_arrays(1.0)
    D, om = 10, np.array([0.05])
    sh = np.exp(-1j * om * D)
    mu = exact_mu_max(lp, om, sh, D)
    assert _rho(lp, om, sh, mu * (1 - 1e-6), D) < 1.0 < _rho(lp, om, sh, mu * (1 + 1e-6), D)


def test_unstable_plant_and_zero_model_give_zero(small_plant):
    """A kept mode scaled to pole radius 1.01: mu_max = 0 (the dense loop is unstable at small mu too);
    Shat = 0: the notch roots never leave the circle, mu_max = 0."""
    lp = arrays(small_plant)
    om, sh = _case(small_plant, 300.0, 1, 1, 0.0)
    a = lp.a.copy()
    r = math.sqrt(a[0, 2] * a[3, 2] - a[1, 2] * a[2, 2])         # mode 2: a lightly damped complex pair
    a[:, 2] *= 1.01 / r
    bad = lp._replace(a=a)
    b = ST.narrowband_bound(*siso_arrays(bad), 1, om, sh)
    assert b.reason == "plant unstable" and b.mu_max == 0.0
    assert _rho(bad, om, sh, 1e-6 / abs(sh[0]) ** 2, 1) > 1.0
    assert ST.narrowband_mu_max(*siso_arrays(lp), 1, om, np.zeros(1)) == 0.0


def test_bad_input():
    lp = gain_arrays(1.0)
    z = siso_arrays(lp)
    with pytest.raises(ST.StabilityInputError, match="omegas_rad"):
        ST.narrowband_mu_max(*z, 1, [0.0], [1.0])
    with pytest.raises(ST.StabilityInputError, match="distinct"):
        ST.narrowband_mu_max(*z, 1, [0.3, 2 * np.pi - 0.3], [1.0, 1.0])
    with pytest.raises(ST.StabilityInputError, match="equal length"):
        ST.narrowband_mu_max(*z, 1, [0.3, 0.5], [1.0])
    with pytest.raises(ST.StabilityInputError, match="delay"):
        ST.narrowband_mu_max(*z, -1, [0.3], [1.0])
    with pytest.raises(InputError, match="omegas_rad"):
        exact_mu_max(lp, [math.pi], [1.0], 1)


# ---------------------------------------------------------------- the phasor rule in closed form

@pytest.mark.parametrize("D", [0, 1, 2, 3, 5, 10, 50])
def test_phasor_a_max_closed_form(D):
    """Closed form == the former root-radius bisection to 1e-6 relative (the bisection's own error:
    np.roots near the circle); the largest root radius straddles 1 at a_max (1 -+ 1e-6). (D = 50 on 9 phases,
    not 23: its bisection on degree-51 polynomials took 3 s of the default run.)"""
    for phi in np.linspace(-1.55, 1.55, 23 if D < 50 else 9):
        a = phasor_a_max(D, phi)
        assert a == pytest.approx(phasor_a_max_bisect(D, phi), rel=1e-6)
        assert phasor_root_radius(D, a * (1 - 1e-6), phi) < 1.0 < phasor_root_radius(D, a * (1 + 1e-6), phi)
    for phi in (math.pi / 2, -math.pi / 2, 2.0, -3.0):
        assert phasor_a_max(D, phi) == 0.0 == phasor_a_max_bisect(D, phi)


def test_stability_bound_uses_the_exact_crossing(rotor_plants):
    """``stability_bound`` (method exact) on the rotor: mu_max == the crossing bound of its Shat; the
    phasor value == 2 a_max/(|S||Shat|) with the closed form."""
    dp = rotor_plants["c3"]
    cfg = FxLMSConfig(model=SecondaryPathModel(kind="perturbed", phase_error_deg=30.0))
    b = bound(dp, cfg, 300.0, 1)
    lp = arrays(dp)
    om, sh = _case(dp, 300.0, 1, 1, 30.0)
    assert b.mu_max == pytest.approx(ST.narrowband_mu_max(*siso_arrays(lp), 1, om, sh), rel=1e-12)
    s = sec(dp, [300.0], 1)[0]
    a = phasor_a_max(b.effective_delay_samples[0], np.deg2rad(b.phase_error_deg[0]))
    assert b.mu_max_phasor == pytest.approx(2 * a / (abs(s) * abs(sh[0])), rel=1e-12)
