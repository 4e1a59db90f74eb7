"""plant.loop.Plant against independent references.

Error measure (``rel_err``): max over frequencies of |H - H_ref| divided by the peak |H_ref| of the
same (output, input) entry over the grid (elementwise ratios blow up at antiresonances, where the
modal sum cancels, for rounding reasons only).
"""
import control
import numpy as np
import pytest
import scipy.signal as sig
from scipy.linalg import block_diag

from plant.discrete import discretize, sinusoid_input_gains, synthetic_plant
from plant.loop import Plant

FS = 20_000.0
F = np.linspace(1.0, 9_990.0, 1_501)
W = 2.0 * np.pi * F


def rel_err(h, ref):
    h, ref = np.asarray(h), np.asarray(ref)
    assert h.shape == ref.shape
    return float((np.abs(h - ref) / np.abs(ref).max(axis=0, keepdims=True)).max())


def ctl_frf(sys, w=W):
    """python-control's FRF, reordered to (n_f, n_out, n_in)."""
    return np.asarray(control.frequency_response(sys, w, squeeze=False).complex).transpose(2, 0, 1)


def zoh_ref(sys, fs=FS):
    return ctl_frf(control.c2d(sys, 1.0 / fs, "zoh"))


def polar_block(f_hz, zeta):
    w = 2 * np.pi * f_hz
    s, wd = -zeta * w, w * np.sqrt(1 - zeta ** 2)
    return np.array([[s, wd], [-wd, s]])


def random_system(blocks, n_in=2, n_out=2, seed=1):
    """A state space in a random, well-conditioned (cond ~ 3) basis of the given real blocks."""
    rng = np.random.default_rng(seed)
    A0 = block_diag(*blocks)
    n = A0.shape[0]
    T = np.eye(n) + 0.4 * rng.standard_normal((n, n))
    A = T @ A0 @ np.linalg.inv(T)
    return control.ss(A, rng.standard_normal((n, n_in)), rng.standard_normal((n_out, n)),
                      rng.standard_normal((n_out, n_in)))


# ---------------------------------------------------------------------- rotor
@pytest.fixture(scope="module")
def rotor_dp():
    from plant.rotor import RotorParams, modal_plant

    return discretize(modal_plant(RotorParams(), "c4"), FS)


@pytest.mark.parametrize("kind", ["acc", "disp"])
def test_rotor_frequency_response_equals_discrete_modal(rotor_dp, kind):
    p = Plant.from_discrete_modal(rotor_dp, output=kind)
    assert p.n_blocks == rotor_dp.n_modes and p.source == "rotor" and p.continuous
    assert p.disturbance_inputs == (0,) and p.actuator_inputs == (1,) and p.error_outputs == (0,)
    f = np.concatenate([F, rotor_dp.omega_rad_s[rotor_dp.omega_rad_s > 0] / (2 * np.pi)])
    assert rel_err(p.frequency_response(f), rotor_dp.frequency_response(f, kind)) < 1e-12


def test_rotor_mixed_outputs(rotor_dp):
    p = Plant.from_discrete_modal(rotor_dp, outputs=[("housing", "acc"), ("actuator", "disp")])
    assert p.output_names == ("housing_acc", "actuator_disp")
    h = p.frequency_response(F)
    assert rel_err(h[:, :1], rotor_dp.frequency_response(F, "acc")[:, :1]) < 1e-12
    assert rel_err(h[:, 1:], rotor_dp.frequency_response(F, "disp")[:, 1:]) < 1e-12


def test_rotor_tone_gains_equal_sinusoid_input_gains(rotor_dp):
    p = Plant.from_discrete_modal(rotor_dp)
    for nu in 2 * np.pi * np.array([37.0, 800.0, 6_000.0]):
        gq, gqd = sinusoid_input_gains(rotor_dp, nu)
        for k in range(2):
            ref = np.stack([gq * rotor_dp.b_in[k], gqd * rotor_dp.b_in[k]], axis=1)
            g = p.tone_gains(nu, k)
            assert g.shape == (rotor_dp.n_modes, 2)
            assert np.abs(g - ref).max() <= 1e-12 * np.abs(ref).max()


def test_rotor_impulse_response_equals_dense_dimpulse(rotor_dp):
    """The block-wise impulse response equals scipy's dimpulse of the dense (A, B, C, D) of the
    DiscreteModalPlant, delayed by one sample."""
    from scipy.signal import dimpulse

    p = Plant.from_discrete_modal(rotor_dp)
    A, B, C, D = rotor_dp.state_space_matrices("acc")
    _, (y,) = dimpulse((A, B[:, [1]], C[[0]], D[[0], [1]].reshape(1, 1), 1 / rotor_dp.fs_hz), n=1_999)
    ref = np.concatenate([[0.0], y[:, 0]])
    h = p.impulse_response(2_000, "c4", "housing", delay_samples=1)
    assert np.abs(h - ref).max() <= 1e-12 * np.abs(ref).max()


def test_rotor_tone_response_is_continuous_frf():
    """A small synthetic modal plant (rigid + 3 modes): tone response = continuous modal sum."""
    mp = synthetic_plant(4, f_max_hz=3_000.0)
    p = Plant.from_discrete_modal(discretize(mp, FS), output="disp")
    assert rel_err(p.tone_response(F), mp.receptance(F)) < 1e-9


# ---------------------------------------------------------------------- state space, continuous
def test_statespace_continuous_two_modes():
    sys = random_system([polar_block(300.0, 0.02), polar_block(2_100.0, 0.05)])
    p = Plant.from_statespace(sys, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    assert p.n_blocks == 2 and p.source == "statespace" and p.continuous
    assert p.input_names == ("u[0]", "u[1]")
    np.testing.assert_allclose(p.block_f_hz, [300.0, 2_100.0], rtol=1e-12)
    np.testing.assert_allclose(p.block_zeta, [0.02, 0.05], rtol=1e-10)
    assert rel_err(p.frequency_response(F), zoh_ref(sys)) < 1e-9
    assert rel_err(p.tone_response(F), ctl_frf(sys)) < 1e-9
    # a selection of inputs/outputs by name and index
    h = p.frequency_response(F[:5], inputs=["u[1]"], outputs=1)
    assert h.shape == (5, 1, 1)
    assert np.allclose(h[:, 0, 0], p.frequency_response(F[:5])[:, 1, 1], rtol=0, atol=0)


def test_statespace_impulse_response_equals_matrix_powers():
    sys = random_system([polar_block(300.0, 0.02), polar_block(2_100.0, 0.05)], seed=4)
    sd = control.c2d(sys, 1.0 / FS, "zoh")
    Ad, Bd, Cd, Dd = (np.asarray(m) for m in (sd.A, sd.B, sd.C, sd.D))
    p = Plant.from_statespace(sys, fs_hz=FS)
    ref = np.zeros(300)
    ref[3] = Dd[1, 0]
    x = Bd[:, 0]
    for m in range(4, 300):
        ref[m] = Cd[1] @ x
        x = Ad @ x
    h = p.impulse_response(300, 0, 1, delay_samples=3)
    assert np.abs(h - ref).max() <= 1e-9 * np.abs(ref).max()


def test_transfer_functions_second_and_fourth_order():
    w1, w2 = 2 * np.pi * 400.0, 2 * np.pi * 1_500.0
    tf2 = control.tf([w1 ** 2], [1, 2 * 0.03 * w1, w1 ** 2])
    tf4 = control.tf([3e3, 1e7, w1 ** 2 * w2 ** 2],
                     np.polymul([1, 2 * 0.03 * w1, w1 ** 2], [1, 2 * 0.01 * w2, w2 ** 2]))
    for tf, nb in ((tf2, 1), (tf4, 2)):
        p = Plant.from_statespace(tf, fs_hz=FS)
        assert p.source == "transferfunction" and p.n_blocks == nb
        assert rel_err(p.frequency_response(F), zoh_ref(tf)) < 1e-9
        assert rel_err(p.tone_response(F), ctl_frf(tf)) < 1e-9
    np.testing.assert_allclose(Plant.from_statespace(tf4, fs_hz=FS).block_f_hz, [400.0, 1_500.0], rtol=1e-10)


def test_mimo_transfer_function_without_slycot():
    """A 1x2 transfer function with the same denominator in both entries (a repeated, decoupled pole)."""
    w1 = 2 * np.pi * 700.0
    den = [1, 2 * 0.02 * w1, w1 ** 2]
    tf = control.tf([[[w1 ** 2], [1.0, 0.0]]], [[den, den]])
    p = Plant.from_statespace(tf, fs_hz=FS, disturbance_inputs=[0])
    assert p.n_blocks == 2 and p.actuator_inputs == (1,)
    ref = np.stack([[w1 ** 2 / np.polyval(den, 1j * W), 1j * W / np.polyval(den, 1j * W)]], 0).transpose(2, 0, 1)
    assert rel_err(p.tone_response(F), ref) < 1e-9


def test_scipy_lti_forms():
    w1 = 2 * np.pi * 900.0
    num, den = [w1 ** 2], [1, 2 * 0.04 * w1, w1 ** 2]
    ref_c = (w1 ** 2 / np.polyval(den, 1j * W))[:, None, None]
    for lti in (sig.lti(num, den), sig.lti(num, den).to_ss(), sig.lti(num, den).to_zpk()):
        p = Plant.from_statespace(lti, fs_hz=FS)
        assert p.source == "lti"
        assert rel_err(p.tone_response(F), ref_c) < 1e-9
        assert rel_err(p.frequency_response(F), zoh_ref(control.tf(num, den))) < 1e-9


# ---------------------------------------------------------------------- state space, discrete
def test_discrete_statespace_and_dlti():
    rng = np.random.default_rng(7)
    z1 = 0.999 * np.exp(1j * 2 * np.pi * 500.0 / FS)
    z2 = 0.99 * np.exp(1j * 2 * np.pi * 3_000.0 / FS)
    A0 = block_diag(*[np.array([[z.real, z.imag], [-z.imag, z.real]]) for z in (z1, z2)])
    T = np.eye(4) + 0.4 * rng.standard_normal((4, 4))
    A = T @ A0 @ np.linalg.inv(T)
    B, C, D = rng.standard_normal((4, 2)), rng.standard_normal((1, 4)), rng.standard_normal((1, 2))
    sysd = control.ss(A, B, C, D, 1.0 / FS)
    p = Plant.from_statespace(sysd, disturbance_inputs=[0], actuator_inputs=[1])
    assert p.fs_hz == FS and not p.continuous and p.ac is None
    f_n = np.abs(np.log([z1, z2])) * FS / (2 * np.pi)  # natural frequencies of the mapped poles
    np.testing.assert_allclose(p.block_f_hz, f_n, rtol=1e-10)
    np.testing.assert_allclose(f_n, [500.0, 3_000.0], rtol=1e-4)
    assert rel_err(p.frequency_response(F), ctl_frf(sysd)) < 1e-9
    # fs_hz equal to 1/dt is accepted; a discrete plant's tone response is its sampled-input FRF
    p2 = Plant.from_statespace(sysd, fs_hz=FS)
    np.testing.assert_array_equal(p2.tone_response(F), p2.frequency_response(F))
    with pytest.raises(ValueError, match="tone_gains"):
        p2.tone_gains(1.0, 0)
    # scipy dlti (transfer-function form) of one of the resonances
    num, den = [0.3, 0.1], np.real(np.poly([z1, np.conj(z1)]))
    dl = sig.dlti(num, den, dt=1.0 / FS)
    pd = Plant.from_statespace(dl)
    assert pd.source == "dlti" and pd.n_blocks == 1
    zz = np.exp(1j * W / FS)
    ref = (np.polyval(num, zz) / np.polyval(den, zz))[:, None, None]
    assert rel_err(pd.frequency_response(F), ref) < 1e-9


def test_discrete_unspecified_dt_needs_fs():
    sysd = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], True)
    with pytest.raises(ValueError, match="fs_hz"):
        Plant.from_statespace(sysd)
    p = Plant.from_statespace(sysd, fs_hz=1_000.0)
    assert p.fs_hz == 1_000.0


# ---------------------------------------------------------------------- real poles, padding
def test_real_poles_odd_count_padded():
    rng = np.random.default_rng(3)
    A0 = np.diag([-100.0, -700.0, -3_000.0])
    T = np.eye(3) + 0.4 * rng.standard_normal((3, 3))
    sys = control.ss(T @ A0 @ np.linalg.inv(T), rng.standard_normal((3, 2)), rng.standard_normal((2, 3)),
                     rng.standard_normal((2, 2)))
    p = Plant.from_statespace(sys, fs_hz=FS)
    assert p.n_blocks == 2
    # the padded state (second state of the last block): no coupling, no input, no output, no pole
    assert p.a[1, 1] == p.a[2, 1] == p.a[3, 1] == 0.0
    assert np.all(p.b[:, 1, 1] == 0.0) and np.all(p.c[:, 1, 1] == 0.0) and np.all(p.bc[:, 1, 1] == 0.0)
    np.testing.assert_array_equal(p.block_f_hz, 0.0)
    assert rel_err(p.frequency_response(F), zoh_ref(sys)) < 1e-9
    assert rel_err(p.tone_response(F), ctl_frf(sys)) < 1e-9
    f0 = np.array([0.0, 1e-3])  # DC: (j nu - pole) never singular here, padding included
    assert np.all(np.isfinite(p.tone_response(f0)))


def test_first_order_lag_transfer_function():
    tf = control.tf([500.0], [1.0, 500.0])
    p = Plant.from_statespace(tf, fs_hz=FS)
    assert p.n_blocks == 1
    zz = np.exp(1j * W / FS)
    e = np.exp(-500.0 / FS)
    ref = ((1 - e) / (zz - e))[:, None, None]  # the exact ZOH of a first-order lag
    assert rel_err(p.frequency_response(F), ref) < 1e-12
    assert rel_err(p.tone_response(F), (500.0 / (1j * W + 500.0))[:, None, None]) < 1e-12


def test_mixed_real_and_complex():
    sys = random_system([polar_block(650.0, 0.03), np.array([[-400.0]])], n_in=1, n_out=2, seed=5)
    p = Plant.from_statespace(sys, fs_hz=FS)
    assert p.n_blocks == 2
    np.testing.assert_allclose(p.block_f_hz, [650.0, 0.0], rtol=1e-12)
    assert rel_err(p.frequency_response(F), zoh_ref(sys)) < 1e-9
    assert rel_err(p.tone_response(F), ctl_frf(sys)) < 1e-9


# ---------------------------------------------------------------------- repeated and defective poles
def test_repeated_nondefective_pole_accepted():
    blk = polar_block(300.0, 0.02)
    sys = random_system([blk, blk], seed=2)
    p = Plant.from_statespace(sys, fs_hz=FS)
    np.testing.assert_allclose(p.block_f_hz, [300.0, 300.0], rtol=1e-9)
    assert rel_err(p.frequency_response(F), zoh_ref(sys)) < 1e-9
    assert rel_err(p.tone_response(F), ctl_frf(sys)) < 1e-9
    # two identical decoupled first-order lags given diagonally (a repeated real pole)
    sysr = control.ss(np.diag([-50.0, -50.0]), np.eye(2), [[1.0, 2.0]], [[0.0, 0.0]])
    pr = Plant.from_statespace(sysr, fs_hz=FS)
    assert rel_err(pr.tone_response(F), ctl_frf(sysr)) < 1e-12


@pytest.mark.parametrize("A", [[[0.0, 1.0], [0.0, 0.0]], [[-30.0, 1.0], [0.0, -30.0]]],
                         ids=["double_integrator", "jordan"])
def test_defective_refused(A):
    sys = control.ss(A, [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    with pytest.raises(ValueError, match="defective") as exc:
        Plant.from_statespace(sys, fs_hz=FS)
    assert "from_modal" in str(exc.value)


def test_defective_double_integrator_transfer_function_refused():
    with pytest.raises(ValueError, match="defective"):
        Plant.from_statespace(control.tf([1.0], [1.0, 0.0, 0.0]), fs_hz=FS)


# ---------------------------------------------------------------------- from_modal
def test_from_modal_rigid_and_damped_modes():
    w = 2 * np.pi * np.array([0.0, 120.0, 900.0])
    z = np.array([0.0, 0.02, 0.05])
    phi_in = np.array([[0.5, 1.0, -0.7], [0.2, -0.3, 0.9]])
    phi_out = np.array([[1.0, 0.4, 0.6]])
    s = 1j * W[:, None]
    modal = 1.0 / (s * s + 2 * z * w * s + w * w)  # (n_f, n_modes)
    disp = np.einsum("om,fm,im->foi", phi_out, modal, phi_in)
    for kind, factor in (("disp", 1.0), ("vel", 1j * W), ("acc", -W ** 2)):
        p = Plant.from_modal(w, z, phi_in, phi_out, FS, output=kind)
        assert p.source == "modal" and p.n_blocks == 3
        assert rel_err(p.tone_response(F), disp * np.reshape(factor, (-1, 1, 1))) < 1e-9
    # the flexible part against python-control's ZOH of the modal state space
    pf = Plant.from_modal(w[1:], z[1:], phi_in[:, 1:], phi_out[:, 1:], FS)
    n = 2
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(w[1:] ** 2), -np.diag(2 * z[1:] * w[1:])]])
    sys = control.ss(A, np.vstack([np.zeros((n, 2)), phi_in[:, 1:].T]), np.hstack([phi_out[:, 1:], np.zeros((1, n))]), 0)
    assert rel_err(pf.frequency_response(F), zoh_ref(sys)) < 1e-9


def test_from_modal_zoh_double_integrator_by_hand():
    fs = 1_000.0
    T = 1.0 / fs
    p = Plant.from_modal([0.0], 0.0, [[2.0]], [[3.0]], fs)
    np.testing.assert_allclose(p.a[:, 0], [1.0, T, 0.0, 1.0], rtol=1e-15, atol=0)
    np.testing.assert_allclose(p.b[0, :, 0], [2.0 * T * T / 2, 2.0 * T], rtol=1e-15, atol=0)
    f = np.linspace(1.0, 490.0, 200)
    zz = np.exp(2j * np.pi * f / fs)
    # c (zI - A)^{-1} b for A = [[1, T], [0, 1]], b = 2 [T^2/2, T], c = [3, 0]
    ref = 3.0 * 2.0 * (T * T / 2 / (zz - 1) + T * T / (zz - 1) ** 2)
    assert rel_err(p.frequency_response(f), ref[:, None, None]) < 1e-12
    h = p.impulse_response(50, 0, 0)
    m = np.arange(1, 50)
    np.testing.assert_allclose(h[1:], 6.0 * T * T * (m - 0.5), rtol=1e-12)
    assert h[0] == 0.0
    # the tone gains at nu = 0 are the ZOH gains (the defining integral at a pole: the expm path)
    np.testing.assert_allclose(p.tone_gains(0.0, 0), p.b[0].T, rtol=1e-12)


def test_tone_gains_at_dc_equal_zoh_gains():
    """At nu = 0 a constant continuous input and a held one are the same: G = b (closed form, and the
    expm fallback for the rigid mode)."""
    mp = synthetic_plant(5, f_max_hz=4_000.0)
    p = Plant.from_discrete_modal(discretize(mp, FS))
    for k in range(2):
        g = p.tone_gains(0.0, k)
        np.testing.assert_allclose(g, p.b[k].T, rtol=1e-10, atol=1e-14 * np.abs(p.b[k]).max())


def test_tone_gains_at_undamped_resonance_continuous():
    """An undamped mode driven exactly at its frequency: the closed form is 0/0; near and at the pole
    the expm path is used."""
    w0 = 2 * np.pi * 1_000.0
    p = Plant.from_modal([w0], 0.0, [[1.0]], [[1.0]], FS)
    g0 = p.tone_gains(w0, 0)
    g1 = p.tone_gains(w0 * (1 + 1e-3), 0)  # gap 6.3 rad/s * T = 3e-4 < 1e-3: expm path
    g2 = p.tone_gains(w0 * (1 + 1e-2), 0)  # gap 3e-3: closed form, near the pole
    assert np.all(np.isfinite(g0))
    # against the defining integral int_0^T e^{Ac (T - s)} bc e^{j nu s} ds (expm of the 3x3)
    from scipy.linalg import expm

    for nu, g in ((w0, g0), (w0 * (1 + 1e-3), g1), (w0 * (1 + 1e-2), g2)):
        M = np.zeros((3, 3), complex)
        M[0, 1], M[1, 0], M[1, 2], M[2, 2] = 1.0, -w0 ** 2, 1.0, 1j * nu
        ref = expm(M / FS)[:2, 2]
        np.testing.assert_allclose(g[0], ref, rtol=1e-12)


# ---------------------------------------------------------------------- roles and bad input
def test_select_and_roles():
    mp = synthetic_plant(4)
    p = Plant.from_discrete_modal(discretize(mp, FS), outputs=[("housing", "acc"), (1, "disp")])
    q = p.select(disturbance_inputs=[], actuator_inputs=["te", "act"], error_outputs=["housing_acc", 1])
    assert q.disturbance_inputs == () and q.actuator_inputs == (0, 1) and q.error_outputs == (0, 1)
    assert p.actuator_inputs == (1,)  # unchanged
    with pytest.raises(ValueError, match=r"^actuator_inputs: input\(s\) \['te'\] are also disturbance_inputs"):
        p.select(actuator_inputs=["te"])
    with pytest.raises(ValueError, match="actuator_inputs: at least one"):
        p.select(actuator_inputs=[])
    with pytest.raises(ValueError, match="error_outputs: at least one"):
        p.select(error_outputs=[])
    with pytest.raises(ValueError, match="error_outputs: unknown output 'housing'"):
        p.select(error_outputs=["housing"])
    with pytest.raises(ValueError, match="actuator_inputs: input index 2 out of range 0..1"):
        p.select(actuator_inputs=[2])
    with pytest.raises(ValueError, match="actuator_inputs: an input is listed twice"):
        p.select(actuator_inputs=[1, "act"])
    with pytest.raises(ValueError, match="unknown input 'x'"):
        p.index_in("x")
    with pytest.raises(ValueError, match="output index 5"):
        p.index_out(5)


def _sys2():
    return random_system([polar_block(300.0, 0.02)], n_in=2, n_out=1)


@pytest.mark.parametrize("kwargs, match", [
    (dict(), "fs_hz: required for a continuous"),
    (dict(fs_hz=-1.0), "fs_hz: expected a finite number in"),
    (dict(fs_hz=float("nan")), "fs_hz: expected a finite number in"),
    (dict(fs_hz=FS, actuator_inputs=[3]), "actuator_inputs: input index 3 out of range"),
    (dict(fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[0]), "actuator_inputs: input.* also disturbance_inputs"),
    (dict(fs_hz=FS, disturbance_inputs=[0, 1]), "actuator_inputs: at least one"),
    (dict(fs_hz=FS, error_outputs=["y[1]"]), "error_outputs: unknown output"),
    (dict(fs_hz=FS, error_outputs=[1]), "error_outputs: output index 1 out of range 0..0"),
    (dict(fs_hz=FS, input_names=("a",)), "input_names: expected 2"),
    (dict(fs_hz=FS, input_names=("a", "a")), "input_names: names must be unique"),
    (dict(fs_hz=FS, output_names=(3,)), "output_names"),
])
def test_from_statespace_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Plant.from_statespace(_sys2(), **kwargs)


def test_from_statespace_bad_system_and_dt():
    with pytest.raises(TypeError, match="sys: expected a python-control"):
        Plant.from_statespace(np.eye(2), fs_hz=FS)
    sysd = control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 1e-3)
    with pytest.raises(ValueError, match="fs_hz: 2000.0 Hz disagrees"):
        Plant.from_statespace(sysd, fs_hz=2_000.0)
    with pytest.raises(ValueError, match="improper"):
        Plant.from_statespace(control.tf([1.0, 0.0, 0.0], [1.0, 1.0]), fs_hz=FS)


def test_unstable_continuous_accepted():
    sys = control.ss([[0.0, 1.0], [-(2 * np.pi * 100) ** 2, +20.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    p = Plant.from_statespace(sys, fs_hz=FS)
    assert p.block_zeta[0] < 0
    assert rel_err(p.tone_response(F), ctl_frf(sys)) < 1e-9
    assert rel_err(p.frequency_response(F), zoh_ref(sys)) < 1e-9


@pytest.mark.parametrize("args, kwargs, match", [
    (([-1.0], 0.0, [[1.0]], [[1.0]], FS), {}, "omega_rad_s: natural frequencies must be >= 0"),
    (([1.0, 2.0], [0.1], [[1.0, 1.0]], [[1.0, 1.0]], FS), {}, "zeta: expected a scalar or shape"),
    (([1.0], 0.1, [[1.0, 2.0]], [[1.0]], FS), {}, "phi_in: expected shape"),
    (([1.0], 0.1, [[1.0]], [1.0], FS), {}, "phi_out: expected a 2-D array"),
    (([1.0], 0.1, [[1.0]], [[1.0]], 0.0), {}, "fs_hz"),
    (([1.0], 0.1, [[1.0]], [[1.0]], FS), dict(output="jerk"), "output: output kind must be one of"),
    (([1.0], 0.1, [[1.0]], [[np.nan]], FS), {}, "phi_out: every entry must be finite"),
    (([1.0], 0.1, [[1.0]], [[1.0]], FS), dict(output_names=("a", "b")), "output_names: expected 1"),
    (([1.0], 0.1, [[1.0]], [[1.0]], FS), dict(disturbance_inputs=[0]), "actuator_inputs: at least one"),
])
def test_from_modal_bad_input(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        Plant.from_modal(*args, **kwargs)


def test_from_discrete_modal_bad_input():
    dp = discretize(synthetic_plant(4), FS)
    with pytest.raises(TypeError, match="dp: expected"):
        Plant.from_discrete_modal(synthetic_plant(4))
    with pytest.raises(ValueError, match="^outputs: give one kind"):
        Plant.from_discrete_modal(dp, output="acc", outputs=[("housing", "acc")])
    with pytest.raises(ValueError, match="outputs: unknown output 'nope'"):
        Plant.from_discrete_modal(dp, outputs=[("nope", "acc")])
    with pytest.raises(ValueError, match="outputs: output kind"):
        Plant.from_discrete_modal(dp, outputs=[("housing", "speed")])
    with pytest.raises(ValueError, match="outputs: expected a sequence"):
        Plant.from_discrete_modal(dp, outputs=["housing"])
    with pytest.raises(ValueError, match="output: output kind"):
        Plant.from_discrete_modal(dp, output="force")


def test_direct_construction_validates_shapes():
    p = Plant.from_modal([1.0, 2.0], 0.1, [[1.0, 1.0]], [[1.0, 1.0]], FS)
    import dataclasses

    with pytest.raises(ValueError, match=r"a: expected shape \(4, n_blocks\)"):
        dataclasses.replace(p, a=p.a[:3])
    with pytest.raises(ValueError, match="b: expected shape"):
        dataclasses.replace(p, b=p.b[:, :, :1])
    with pytest.raises(ValueError, match="d: expected shape"):
        dataclasses.replace(p, d=np.zeros((2, 1)))
    with pytest.raises(ValueError, match="ac, bc: give both"):
        dataclasses.replace(p, ac=None)
    with pytest.raises(ValueError, match="c: expected real"):
        dataclasses.replace(p, c=p.c + 0j)
    with pytest.raises(ValueError, match="n_taps"):
        p.impulse_response(0, 0, 0)
    with pytest.raises(ValueError, match="delay_samples"):
        p.impulse_response(5, 0, 0, delay_samples=-1)
    assert p.a.flags.c_contiguous and p.b.flags.c_contiguous and p.c.flags.c_contiguous
