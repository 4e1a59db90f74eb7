"""The multichannel narrowband step-size bound (controllers.stability.multichannel_bound, wired in as
avc.engine.bounds.multichannel_mu_max) against the dense closed-loop matrix
(avc.engine.bounds.multichannel_loop_matrix): the reference is the dense spectral-radius bisection
_dense_mu_max run to rel = 1e-10 (it converges from below, onto radius = 1 - 1e-12); the structured
mu_max must agree within 1e-6 relative (measured: <= 6.4e-10 on every case here, always above the
reference, which stops 1e-12 inside the circle) and the dense loop must be stable at mu_max (1 - 1e-6)
and unstable at mu_max (1 + 1e-6).

Plants: the 75-mode rotor with two actuators on one housing sensor (c3+c4, c1_force+c4: J = 2, K = 1),
with two sensors (housing + drv12.uz: c3+c4 is J = K = 2, c4 alone is J = 1, K = 2) and a python-control
2-mode plant with two actuators and one or two acceleration outputs (a direct feedthrough D != 0).
Units: frequencies in Hz, angles in rad/sample, mu in the loop's units (1/(error unit)^2)."""
import math

import numpy as np
import pytest

import avc
from avc.engine import bounds as BD
from avc.engine.arrays import loop_arrays
from avc.engine.paths import secondary_path, siso_arrays
from avc.threads import blas_threads
from controllers import stability as ST
from controllers.fxlms import FxLMSConfig, SecondaryPathModel

SENSORS2 = ("housing", "drv12.uz")
MESH_HZ = (150.0, 189.8, 300.0, 500.0, 800.0)
REL = 1e-6          # agreement with the dense reference, and the +- step of the radius check


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """The dense eigenvalue problems on one BLAS thread (as avc runs them): quicker on a busy machine."""
    with blas_threads(1):
        yield


@pytest.fixture(scope="module")
def rotor():
    scn = avc.load_scenario()
    out = {}
    for name, concept, sensors in (("c3+c4", "c3+c4", ("housing",)), ("c1_force+c4", "c1_force+c4", ("housing",)),
                                   ("c3+c4 x2", "c3+c4", SENSORS2), ("c4 x2", "c4", SENSORS2)):
        p = avc.rotor_plant(scn, concept, sensors=sensors)
        out[name] = (p, loop_arrays(p))
    return out


def small_plant(n_out: int, fs_hz: float = 8000.0):
    """Two modes (400 Hz, 2 %; 1100 Hz, 3 %) in modal coordinates, inputs (disturbance, actuator 1,
    actuator 2), outputs: ``n_out`` accelerations (so D = phi_out phi_in^T != 0)."""
    import control

    w, z = 2 * np.pi * np.array([400.0, 1100.0]), np.array([0.02, 0.03])
    A = np.zeros((4, 4))
    for i in range(2):
        A[2 * i, 2 * i + 1], A[2 * i + 1, 2 * i], A[2 * i + 1, 2 * i + 1] = 1.0, -w[i] ** 2, -2 * z[i] * w[i]
    phi_in = np.array([[1.0, 0.6], [0.8, -0.5], [0.3, 1.0]])          # (input, mode)
    phi_out = np.array([[1.0, 0.7], [0.4, -0.9]])[:n_out]             # (output, mode)
    B = np.zeros((4, 3))
    B[1::2] = phi_in.T
    C = np.zeros((n_out, 4))
    C[:, 0::2], C[:, 1::2] = -phi_out * w ** 2, -phi_out * 2 * z * w
    sys = control.ss(A, B, C, phi_out @ phi_in.T)
    return avc.Plant.from_statespace(sys, fs_hz=fs_hz, disturbance_inputs=[0], actuator_inputs=[1, 2],
                                     error_outputs=list(range(n_out)))


def _lines(plant, f_hz, n_harm=1, delay=1):
    """omegas [rad/sample] and S (K, J, H) of the harmonics of f_hz, with the delay."""
    harm = np.arange(1, n_harm + 1)
    return 2 * np.pi * harm * f_hz / plant.fs_hz, np.moveaxis(secondary_path(plant, harm * f_hz, delay), 0, -1)


def _rho(lp, om, sh, mu, delay):
    return BD._radius(BD.multichannel_loop_matrix(lp, om, sh, mu, delay))


def _check(lp, om, sh, delay):
    """The structured bound against the dense reference (see the module docstring); returns (bound, ref)."""
    b = ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, delay, om, sh)
    assert b.reason == "crossing" and 0.0 < b.mu_max < math.inf
    # the reference's first bracket [mu/3, 4 mu/3] from the structured value (its scale only: a bracket
    # that did not hold would be widened by _dense_mu_max); ~35 dense eigenvalue problems
    ref = BD._dense_mu_max(lp, om, sh, delay, mu_guess=b.mu_max / 3.0, rel=1e-10)
    assert b.mu_max == pytest.approx(ref, rel=REL)
    assert _rho(lp, om, sh, b.mu_max * (1 - REL), delay) < 1.0 < _rho(lp, om, sh, b.mu_max * (1 + REL), delay)
    # the avc wiring returns this very number, as it stands and with its one dense check at (1 - 1e-6)
    # mu_max (verify=True: the check passed, no fallback)
    assert BD.multichannel_mu_max(lp, om, sh, delay, mu_guess=1.0) == b.mu_max
    assert BD.multichannel_mu_max(lp, om, sh, delay, mu_guess=1.0, verify=True) == b.mu_max
    return b, ref


@pytest.mark.parametrize("mesh_hz", MESH_HZ)
@pytest.mark.parametrize("case", ["c3+c4", "c1_force+c4", "c3+c4 x2", "c4 x2"])
def test_rotor_exact_model(rotor, case, mesh_hz):
    """J x K = 2 x 1, 2 x 1, 2 x 2, 1 x 2 on the 75-mode rotor, 1 harmonic, delay 1, exact model."""
    p, lp = rotor[case]
    om, s = _lines(p, mesh_hz)
    _check(lp, om, s, 1)


@pytest.mark.parametrize("case,mesh_hz,n_harm,delay,phase_deg", [
    ("c3+c4", 300.0, 2, 1, 0.0), ("c3+c4 x2", 150.0, 2, 2, 30.0), ("c1_force+c4", 500.0, 1, 3, -40.0),
    ("c3+c4 x2", 800.0, 1, 3, 40.0), ("c4 x2", 300.0, 2, 2, -30.0)])
def test_rotor_harmonics_delay_phase_error(rotor, case, mesh_hz, n_harm, delay, phase_deg):
    """Two harmonics, delays 1-3 and a model phase error on every path (+-30, 40 deg)."""
    p, lp = rotor[case]
    om, s = _lines(p, mesh_hz, n_harm, delay)
    _check(lp, om, s * np.exp(-1j * np.deg2rad(phase_deg)), delay)


def test_rotor_model_gain_error_square(rotor):
    """K = J = 2 with Shat = S diag(1, 0.5) (both eigenvalues of S Shat^H keep Re > 0) at 500 Hz."""
    p, lp = rotor["c3+c4 x2"]
    om, s = _lines(p, 500.0)
    _check(lp, om, s * np.array([1.0, 0.5])[None, :, None], 1)


@pytest.mark.parametrize("n_out", [1, 2])
@pytest.mark.parametrize("mesh_hz,n_harm,delay,phase_deg", [
    (150.0, 1, 1, 0.0), (300.0, 2, 1, 30.0), (420.0, 1, 3, -30.0), (800.0, 2, 2, 0.0), (1500.0, 1, 5, 20.0)])
def test_small_python_control_plant(n_out, mesh_hz, n_harm, delay, phase_deg):
    """The 2-mode python-control plant, 2 actuators, 1 or 2 acceleration outputs (420 Hz: next to the
    400 Hz mode)."""
    p = small_plant(n_out)
    lp = loop_arrays(p)
    om, s = _lines(p, mesh_hz, n_harm, delay)
    _check(lp, om, s * np.exp(-1j * np.deg2rad(phase_deg)), delay)


@pytest.mark.parametrize("case", ["c3+c4", "c3+c4 x2", "c4 x2"])
def test_grid_is_fine_enough(rotor, case):
    """The default grid finds the same first crossing as a 15x finer one (grid_factor 0.01), to 1e-10,
    over 10 random cases (40-2400 Hz, 1-3 harmonics, delay 1-5, a model = S T e^{-j phi} with
    T = I + 0.3 (complex normal) and |phi| < 57 deg, kept if the classical condition holds)."""
    p, lp = rotor[case]
    J, K = lp.bu.shape[0], lp.ce.shape[0]
    rng = np.random.default_rng(3)
    n = 0
    while n < 10:
        nh, D, f = int(rng.integers(1, 4)), int(rng.integers(1, 6)), rng.uniform(40.0, 2400.0)
        om, s = _lines(p, f, nh, D)
        T = np.eye(J)[None] + 0.3 * (rng.standard_normal((nh, J, J)) + 1j * rng.standard_normal((nh, J, J)))
        sh = np.einsum("kjh,hji->kih", s, T) * np.exp(-1j * rng.uniform(-1.0, 1.0, nh))
        if not all(np.all(np.linalg.eigvals(s[:, :, h] @ sh[:, :, h].conj().T if K <= J
                                            else sh[:, :, h].conj().T @ s[:, :, h]).real > 0) for h in range(nh)):
            continue
        n += 1
        a = ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, D, om, sh)
        b = ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, D, om, sh, grid_factor=0.01)
        assert a.reason == b.reason == "crossing"
        assert a.mu_max == pytest.approx(b.mu_max, rel=1e-10)


def test_two_eigenvalues_crossing_in_one_grid_cell():
    """A 3 x 3 plant (3 modes, 3 actuators, 3 sensors) where two eigenvalues of K(theta) cross the real
    axis 0.0015 rad apart inside one grid cell (they turn together with z^{-D-1}): the product of the
    signs of Im kappa does not change across the cell, the count of eigenvalues above the axis does.
    A sign-change search on the product alone returns 0.0740 (the next crossing) for 0.0601."""
    import control

    rng = np.random.default_rng(2)
    fm, zm = rng.uniform(200, 2500, 3), rng.uniform(0.005, 0.05, 3)
    w = 2 * np.pi * fm
    A = np.zeros((6, 6))
    for i in range(3):
        A[2 * i, 2 * i + 1], A[2 * i + 1, 2 * i], A[2 * i + 1, 2 * i + 1] = 1.0, -w[i] ** 2, -2 * zm[i] * w[i]
    phi_in, phi_out = rng.standard_normal((4, 3)), rng.standard_normal((3, 3))
    B = np.zeros((6, 4))
    B[1::2] = phi_in.T
    C = np.zeros((3, 6))
    C[:, 0::2], C[:, 1::2] = -phi_out * w ** 2, -phi_out * 2 * zm * w
    p = avc.Plant.from_statespace(control.ss(A, B, C, phi_out @ phi_in.T), fs_hz=8000.0, disturbance_inputs=[0],
                                  actuator_inputs=[1, 2, 3], error_outputs=[0, 1, 2])
    lp = loop_arrays(p)
    om, s = _lines(p, 2995.635, 1, 3)
    T = np.array([[0.807 + 0.166j, -0.196 + 0.05j, 0.179 + 0.62j], [0.192 + 0.41j, 1.425 - 0.249j, 0.21 - 0.171j],
                  [0.035 + 0.262j, 0.133 - 0.621j, 0.605 - 0.276j]])
    sh = (s[:, :, 0] @ T)[:, :, None] * np.exp(-0.026j)
    b, ref = _check(lp, om, sh, 3)
    assert b.mu_max < 0.065


@pytest.mark.parametrize("mesh_hz,delay", [(200.0, 1), (450.0, 2), (900.0, 1)])
def test_twin_channels_cross_together(mesh_hz, delay):
    """Two identical decoupled channels (one 500 Hz, 2 % mode each; the second's actuator gain doubled):
    the eigenvalues of K(theta) are kappa and 4 kappa at every theta, so both cross the real axis at the
    same angles; mu_max belongs to the larger one (mu = R/(4 kappa))."""
    import control

    w, z = 2 * np.pi * 500.0, 0.02
    A = np.zeros((4, 4))
    for i in range(2):
        A[2 * i, 2 * i + 1], A[2 * i + 1, 2 * i], A[2 * i + 1, 2 * i + 1] = 1.0, -w ** 2, -2 * z * w
    B = np.zeros((4, 3))
    B[1, 0] = B[3, 0] = B[1, 1] = 1.0
    B[3, 2] = 2.0
    C = np.zeros((2, 4))
    C[0, 0] = C[1, 2] = -w ** 2
    C[0, 1] = C[1, 3] = -2 * z * w
    p = avc.Plant.from_statespace(control.ss(A, B, C, [[1.0, 1.0, 0.0], [1.0, 0.0, 2.0]]), fs_hz=8000.0,
                                  disturbance_inputs=[0], actuator_inputs=[1, 2], error_outputs=[0, 1])
    lp = loop_arrays(p)
    om, s = _lines(p, mesh_hz, 1, delay)
    assert s[0, 1, 0] == 0 and s[1, 0, 0] == 0 and s[1, 1, 0] == pytest.approx(2 * s[0, 0, 0], rel=1e-9)
    _check(lp, om, s, delay)


def test_single_path_equals_the_siso_bound(rotor):
    """J = K = 1 through multichannel_bound: the SISO crossing bound to 1e-10 (measured 6e-12 at worst
    over 150 random cases; the arithmetic differs: complex exponentials, another indicator)."""
    p = avc.rotor_plant(avc.load_scenario(), "c4")
    lp = loop_arrays(p)
    for f, nh, D, ph in ((300.0, 1, 1, 0.0), (150.0, 3, 3, 60.0), (800.0, 2, 2, -45.0)):
        om, s = _lines(p, f, nh, D)
        sh = s * np.exp(-1j * np.deg2rad(ph))
        a = ST.narrowband_bound(*siso_arrays(lp), D, om, sh[0, 0])
        b = ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, D, om, sh)
        assert b.mu_max == pytest.approx(a.mu_max, rel=1e-10)
        assert b.branch_rates == pytest.approx(a.branch_rates, rel=1e-10)


def test_notch_rates_and_an_outward_branch(rotor):
    """Exact model, one harmonic: the notch roots leave at eig(S S^H)/2 (the slowest is reported; 1e-9
    relative). Shat = S diag(1, -1) on K = J = 2: one eigenvalue of S Shat^H has Re < 0, its branch moves
    outward, mu_max = 0, and the dense loop is unstable at a small mu."""
    p, lp = rotor["c3+c4 x2"]
    om, s = _lines(p, 500.0)
    b = ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, 1, om, s)
    ev = np.linalg.eigvalsh(s[:, :, 0] @ s[:, :, 0].conj().T)
    assert b.branch_rates[0] == pytest.approx(0.5 * ev.min(), rel=1e-9)
    bad = s * np.array([1.0, -1.0])[None, :, None]
    z = ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, 1, om, bad)
    assert z.mu_max == 0.0 and z.reason.startswith("notch branch outward") and z.branch_rates[0] < 0
    assert _rho(lp, om, bad, 1e-3 * b.mu_max, 1) > 1.0


def test_stability_bound_uses_the_structured_bound(rotor):
    """avc.engine.bounds.stability_bound (narrowband, exact model) on c3+c4 at 300 Hz: mu_max is the
    structured bound, radius_at_default the dense radius at mu_fraction mu_max (< 1)."""
    p, lp = rotor["c3+c4"]
    cfg = FxLMSConfig(form="narrowband", harmonics=(1.0,), model=SecondaryPathModel(kind="exact"))
    sb = BD.stability_bound(p, lp, cfg, 300.0, 1)
    om, s = _lines(p, 300.0)
    assert sb.mu_max == ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, 1, om, s).mu_max
    assert sb.radius_at_default == _rho(lp, om, s, cfg.mu_fraction * sb.mu_max, 1) < 1.0


def test_radius_at_default_is_solved_only_when_read(monkeypatch):
    """The radius at the default mu is one dense eigenvalue problem, as costly as the bound: a c3+c4 run
    that does not report it (fxlms_case loop_radius=False, as compare runs its pairs) never solves it, and
    one that does reports the dense radius at mu_fraction mu_max (< 1), solved once however often read."""
    from avc.studies.fxlms import fxlms_case

    calls = []
    solve = BD._radius_at
    monkeypatch.setattr(BD, "_radius_at", lambda *a: calls.append(1) or solve(*a))
    scn = avc.load_scenario()
    js = fxlms_case(scn, "c3+c4", 300.0, duration_s=0.05, loop_radius=False)
    assert js["radius_at_default"] is None and calls == []
    js, r = fxlms_case(scn, "c3+c4", 300.0, duration_s=0.05, keep_result=True)
    assert len(calls) <= 1      # (0 if a bound of the same plant, kept by its memo, was read before)
    p = avc.rotor_plant(scn, "c3+c4")
    om, s = _lines(p, 300.0)
    assert js["radius_at_default"] == _rho(loop_arrays(p), om, s, 0.3 * r.mu_max, 1) < 1.0
    n0 = len(calls)
    sb = BD.compute_stability_bound(p, loop_arrays(p), FxLMSConfig(), 300.0, 1)   # (not the plant's memo)
    assert len(calls) == n0
    assert sb.radius_at_default == sb.radius_at_default == js["radius_at_default"] and len(calls) == n0 + 1


def test_a_bound_that_fails_its_check_falls_back_to_the_bisection(rotor, monkeypatch):
    """If the structured bound were 2x too large (a missed crossing), the dense check at (1 - 1e-6)
    mu_max (verify=True) fails and multichannel_mu_max returns the dense bisection instead (0.1 %, from
    below); without verify (the default) it solves no dense eigenvalue problem and returns the
    structured value as it stands. compute_stability_bound passes verify on."""
    p, lp = rotor["c3+c4"]
    om, s = _lines(p, 300.0)
    true = ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, 1, om, s).mu_max
    wrong = ST.NarrowbandBound(2.0 * true, 0.0, "crossing", (1.0,), 0)
    monkeypatch.setattr(BD, "multichannel_bound", lambda *a, **k: wrong)
    mu = BD.multichannel_mu_max(lp, om, s, 1, mu_guess=true, verify=True)
    assert true / 1.001 <= mu <= true
    dense = []
    radius = BD._radius
    monkeypatch.setattr(BD, "_radius", lambda A: dense.append(A.shape) or radius(A))
    assert BD.multichannel_mu_max(lp, om, s, 1, mu_guess=true) == 2.0 * true and dense == []
    cfg = FxLMSConfig(form="narrowband", harmonics=(1.0,), model=SecondaryPathModel(kind="exact"))
    assert BD.compute_stability_bound(p, lp, cfg, 300.0, 1).mu_max == 2.0 * true and dense == []
    assert true / 1.001 <= BD.compute_stability_bound(p, lp, cfg, 300.0, 1, verify=True).mu_max <= true
    assert dense and all(d == dense[0] for d in dense)


def test_real_eig_indicator_sign_and_closed_form_eigenvalues():
    """stack_eigvals == LAPACK (1e-12 of the largest, as sets) for M = 1, 2, 3; the indicator has the
    sign of prod Im kappa and equals the resultant form prod_{l,q} (kappa_l - conj kappa_q) / ((2j)^M
    (-1)^(M(M-1)/2)) to 1e-12 relative."""
    rng = np.random.default_rng(0)
    for M in (1, 2, 3):
        m = rng.standard_normal((200, M, M)) + 1j * rng.standard_normal((200, M, M))
        ev = ST.stack_eigvals(m)
        ref = np.linalg.eigvals(m)
        for e, r in zip(ev, ref):
            assert np.max(np.min(np.abs(e[:, None] - r[None, :]), axis=1)) <= 1e-12 * np.max(np.abs(r))
        f = ST.real_eig_indicator(ev)
        assert np.all(np.sign(f) == np.sign(np.prod(ref.imag, axis=1)))
        res = np.prod(ref[:, :, None] - ref.conj()[:, None, :], axis=(1, 2)) / ((2j) ** M * (-1) ** (M * (M - 1) // 2))
        np.testing.assert_allclose(f, res.real, rtol=1e-12, atol=0)


def test_bad_input(rotor):
    _, lp = rotor["c3+c4"]
    om, sh = np.array([0.1]), np.ones((1, 2, 1), dtype=complex)
    with pytest.raises(ST.StabilityInputError, match="shat_gains"):
        ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, 1, om, np.ones((2, 1, 1)))
    with pytest.raises(ST.StabilityInputError, match="must agree"):
        ST.multichannel_bound(lp.a, lp.bu, lp.ce, np.zeros((2, 2)), 1, om, sh)
    with pytest.raises(ST.StabilityInputError, match="delay"):
        ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, -1, om, sh)
    with pytest.raises(ST.StabilityInputError, match="omegas_rad"):
        ST.multichannel_bound(lp.a, lp.bu, lp.ce, lp.deu, 1, [math.pi], sh)
