"""Multichannel FxLMS on the rotor (issue 11): the converged forces against closed forms.

* one housing sensor, J = 2 (c3+c4), exact models, zero initial weights, no leakage: the minimum-norm
  frequency-domain forces (combine_study, "force" effort) within 1 % (the ZOH is a common factor of both
  actuators' paths: the split is the same and the magnitude within sinc(wT/2), 0.26 % at 800 Hz);
* leakages beta_j in a fixed ratio: the two-weight loop settles where 2 beta_j W_j = -S_j^* E, i.e.
  W = -(S^H S + 2B)^-1 S^H d = (weighted min-effort forces, weights = beta) * q/(1 + q),
  q = sum_j |S_j|^2/(2 beta_j) (Woodbury; S the discrete paths);
* K = J = 2 (housing and drv12.uz, c3+c4 at 500 Hz, sigma_max/sigma_min of S = 2.2): -S^-1 d;
* a model Shat = S T with T = diag(1, -1) makes one eigenvalue of Shat^H S negative (Sylvester: the
  eigenvalues of T S^H S have the inertia of T): refused, and with check_stability=False it diverges;
  T = diag(1, 0.5) keeps both positive and converges to the same -S^-1 d;
* J = K = 1 is the same kernel: fxlms_case("c4") is run_closed_loop bit for bit, and the J = 2 pass
  with a dead second actuator (no input gain) reproduces the single-channel error history.
"""
import dataclasses
import math

import numpy as np
import pytest

from avc.engine.loop import run_closed_loop
from avc.engine.paths import primary_path, secondary_path
from avc.engine.rotor import rotor_loop
from avc.errors import StabilityError
from avc.scenario import load_scenario
from avc.studies.combine import combine_study
from avc.studies.fxlms import fxlms_case
from controllers.fxlms import FxLMSConfig, SecondaryPathModel

INF = math.inf
SQUARE = ("housing", "drv12.uz")      # with c3+c4 at 500 Hz: cond(S) = 2.2


@pytest.fixture(scope="module")
def scn():
    return load_scenario()


def _forces(js):
    return np.array([a["force_n"][0] * np.exp(1j * np.deg2rad(a["force_phase_deg"][0])) for a in js["actuators"]])


@pytest.mark.parametrize("f_hz", [300.0, 500.0, 800.0])
def test_one_sensor_converges_to_the_minimum_norm_forces(scn, f_hz):
    assert scn.excitation.te_amplitude_m == scn.time.te_harmonics_m[0]   # the same TE on both sides
    js = fxlms_case(scn, "c3+c4", f_hz, snr_err_db=INF)
    assert not js["diverged"] and js["converged_s"] is not None
    F = _forces(js)
    fd = combine_study(scn, "c3+c4", "force", f_hz=np.array([f_hz])).force_n[0]
    # magnitudes within 1 % of the continuous min-norm forces (measured: 300 Hz +0.08/+0.02 %,
    # 500 Hz +0.15/+0.24 %, 800 Hz +0.56/+0.18 %: the ZOH equivalent also aliases, per path)
    np.testing.assert_allclose(np.abs(F), np.abs(fd), rtol=0.01)
    assert abs(abs(F[0] / F[1]) / abs(fd[0] / fd[1]) - 1) < 0.01
    # against the discrete paths' own min-norm forces -S^H d/|S|^2: to 1e-9 (measured ~1e-13; the
    # split's phase against the continuous one is off by 0.19, 0.68, 1.65 deg at 300, 500, 800 Hz)
    rl = rotor_loop(scn, "c3+c4", f_hz, 0.01)
    S = secondary_path(rl.plant, [f_hz], scn.time.delay_samples)[0, 0]
    d = primary_path(rl.plant, [f_hz])[0, 0, 0] * scn.time.te_harmonics_m[0]
    Fc = -np.conj(S) * d / np.sum(np.abs(S) ** 2)
    np.testing.assert_allclose(np.abs(F), np.abs(Fc), rtol=1e-9)
    assert abs((F[0] / F[1]) / (Fc[0] / Fc[1]) - 1) < 1e-9
    # the totals are the sum of the actuators
    assert js["totals"]["force_n"][0] == pytest.approx(float(np.sum(np.abs(F))), rel=1e-12)


def test_leakage_ratio_gives_the_weighted_split(scn):
    f_hz, beta0, ratio = 300.0, 1e-4, 4.0
    leaks = (beta0, ratio * beta0)
    js = fxlms_case(scn, "c3+c4", f_hz, snr_err_db=INF, leak=leaks, duration_s=3.0)
    assert not js["diverged"]
    F = _forces(js)
    rl = rotor_loop(scn, "c3+c4", f_hz, 0.01)
    S = secondary_path(rl.plant, [f_hz], scn.time.delay_samples)[0, 0]          # (J,)
    q = float(np.sum(np.abs(S) ** 2 / (2 * np.asarray(leaks))))
    w = combine_study(scn, "c3+c4", weights=leaks, f_hz=np.array([f_hz])).force_n[0]
    # closed form: weighted min-effort forces shrunk by q/(1+q) (q = 7.4 here: 0.88); within 1 %
    np.testing.assert_allclose(np.abs(F), np.abs(w) * q / (1 + q), rtol=0.01)
    assert abs((F[0] / F[1]) / (w[0] / w[1]) - 1) < 0.01
    # and the ratio matters: the unweighted split differs by far more than the tolerance
    fd = combine_study(scn, "c3+c4", "force", f_hz=np.array([f_hz])).force_n[0]
    assert abs(abs(fd[0] / fd[1]) / abs(F[0] / F[1]) - 1) > 0.5


def _square_case(scn, f_hz=500.0):
    rl = rotor_loop(scn, "c3+c4", f_hz, 2.0, sensors=SQUARE)
    S = secondary_path(rl.plant, [f_hz], scn.time.delay_samples)[0]             # (K, J)
    d = primary_path(rl.plant, [f_hz])[0, :, 0] * scn.time.te_harmonics_m[0]     # (K,)
    return rl, S, d


def _run(scn, rl, shat=None, mu=None, check=True):
    model = SecondaryPathModel(kind="exact")
    cfg = FxLMSConfig(form="narrowband", harmonics=(1,), mu=mu, model=model)
    return run_closed_loop(rl.plant, rl.drive, cfg, displacement_outputs=rl.displacement_outputs,
                           delay_samples=scn.time.delay_samples, check_stability=check,
                           model_override=None if shat is None else ("gains", shat[:, :, None]))


def _run_forces(r):
    return np.array([a["force_amp_n"][0] * np.exp(1j * a["force_phase_rad"][0]) for a in r.actuators])


def test_square_invertible_path_matrix_gives_minus_s_inverse_d(scn):
    rl, S, d = _square_case(scn)
    assert np.linalg.cond(S) < 3
    r = _run(scn, rl)
    assert not r.diverged
    F = _run_forces(r)
    F_cf = -np.linalg.solve(S, d)
    # both errors cancelled: |F| and the split within 1 % of -S^-1 d (measured: see the report)
    np.testing.assert_allclose(np.abs(F), np.abs(F_cf), rtol=0.01)
    assert abs((F[0] / F[1]) / (F_cf[0] / F_cf[1]) - 1) < 0.01
    assert min(r.attenuation_db) > 40


def test_model_error_sign_of_the_eigenvalues_decides(scn):
    rl, S, d = _square_case(scn)
    mu = _run(scn, rl).mu
    bad, good = S @ np.diag([1.0, -1.0]), S @ np.diag([1.0, 0.5])
    ev_bad = np.linalg.eigvals(bad.conj().T @ S)
    ev_good = np.linalg.eigvals(good.conj().T @ S)
    assert np.sum(ev_bad.real < 0) == 1 and np.all(ev_good.real > 0)
    with pytest.raises(StabilityError, match="eigenvalue of Shat"):
        _run(scn, rl, shat=bad)
    rb = _run(scn, rl, shat=bad, mu=mu, check=False)
    assert rb.diverged
    rg = _run(scn, rl, shat=good, mu=mu)
    assert not rg.diverged
    np.testing.assert_allclose(np.abs(_run_forces(rg)), np.abs(np.linalg.solve(S, d)), rtol=0.01)


def test_single_channel_is_the_same_kernel_bit_for_bit(scn):
    js, r = fxlms_case(scn, "c4", 300.0, snr_err_db=INF, duration_s=0.5, keep_result=True)
    rl = rotor_loop(scn, "c4", 300.0, 0.5)
    cfg = FxLMSConfig(form="narrowband", harmonics=(1,), model=SecondaryPathModel(kind="exact", seed=1))
    r2 = run_closed_loop(rl.plant, rl.drive, cfg, displacement_outputs=rl.displacement_outputs,
                         delay_samples=scn.time.delay_samples, snr_err_db=INF)
    assert r2.mu == r.mu
    np.testing.assert_array_equal(r2.e_dec, r.e_dec)
    np.testing.assert_array_equal(r2.weights, r.weights)
    assert r2.force_amp_n == r.force_amp_n


def test_two_channel_pass_with_a_silent_actuator_equals_the_single_channel_pass(scn):
    """c3+c4 where the controller's model of c3 is 1e-150 x its path: c3's weights stay ~1e-150, so
    the J = 2 pass of the kernel must reproduce the J = 1 pass on c4 alone (the same modes)."""
    f_hz, dur = 300.0, 0.5
    one = rotor_loop(scn, "c4", f_hz, dur)
    two = rotor_loop(scn, "c3+c4", f_hz, dur)
    cfg1 = FxLMSConfig(form="narrowband", harmonics=(1,), model=SecondaryPathModel(kind="exact"))
    r1 = run_closed_loop(one.plant, one.drive, cfg1, displacement_outputs=one.displacement_outputs,
                         delay_samples=scn.time.delay_samples)
    S = secondary_path(two.plant, [f_hz], scn.time.delay_samples)[0]            # (1, 2)
    shat = S * np.array([1e-150, 1.0])[None, :]
    cfg2 = dataclasses.replace(cfg1, mu=r1.mu)
    r2 = run_closed_loop(two.plant, two.drive, cfg2, displacement_outputs=two.displacement_outputs,
                         delay_samples=scn.time.delay_samples, check_stability=False,
                         model_override=("gains", shat[:, :, None]))
    scale = float(np.max(np.abs(r1.e_dec)))
    err = float(np.max(np.abs(r2.e_dec - r1.e_dec)))
    assert err <= 1e-12 * scale, err / scale
    assert np.max(np.abs(np.asarray(r2.weights)[0])) < 1e-100
    np.testing.assert_allclose(np.asarray(r2.weights)[1], np.asarray(r1.weights)[0], rtol=1e-12, atol=1e-15)


def test_runup_three_harmonics_multichannel_exact_te():
    """c3+c4, 250 -> 350 Hz in 4 s, H = 3 (TE 10, 5, 2 um), exact model tracking the instantaneous
    frequency: it runs, stays finite, and every line is attenuated at the end of the ramp. One mu for
    all lines: |S_h|^2 at h2, h3 is 27-29x below h1 (2.06e-3, 7.7e-5, 7.2e-5 at 350/700/1050 Hz), so
    h2 and h3 adapt that much slower and still lag the ramp (measured: 49.2, 33.9, 6.3 dB; the
    single-channel c4 run-up in 2 s: 41.4, 3.3, -0.7 dB)."""
    scn3 = load_scenario(None, ["time.te_harmonics_m=[1e-5, 5e-6, 2e-6]", "time.te_phases_deg=[0, 30, 60]"])
    js, r = fxlms_case(scn3, "c3+c4", 250.0, harmonics=3, duration_s=4.0, mesh_hz_end=350.0, snr_err_db=INF,
                       keep_result=True)
    assert js["model_tracking"] == "instantaneous" and js["harmonics"] == [1, 2, 3]
    assert not js["diverged"]
    for a in (r.e_dec, r.f_dec, r.weights, r.tail_e):
        assert np.all(np.isfinite(np.asarray(a)))
    att = np.array(js["attenuation_db"])
    assert np.all(att > np.array([40.0, 25.0, 3.0])), att
    # the loop's forces stay bounded: each within 3x the constant-speed min-norm force sum at 350 Hz
    for h, te in enumerate(scn3.time.te_harmonics_m):
        fd = combine_study(scn3, "c3+c4", "force", f_hz=np.array([(h + 1) * 350.0])).sum_force_n[0]
        fd *= te / scn3.excitation.te_amplitude_m   # combine_study prices excitation.te_amplitude_m of TE
        assert js["totals"]["force_n"][h] < 3 * fd
    assert len(js["actuators"]) == 2 and all(len(a["force_n"]) == 3 for a in js["actuators"])
