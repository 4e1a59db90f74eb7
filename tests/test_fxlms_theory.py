"""fxlms.md results 1-6, each against its closed form (tolerances stated per test)."""
import math

import numpy as np
import pytest

from avc.engine.bounds import exact_mu_max
from avc.engine.metrics import tail_window
from loop_helpers import gain_arrays, prim, run, sec
from controllers.fxlms import (FxLMSConfig, SecondaryPathModel, leakage_ratio, lms_misadjustment, phasor_a_max,
                               phasor_root_radius, run_fir_fxlms, run_narrowband, run_phasor)
from plant.discrete import discretize, synthetic_plant
from plant.excitation import mesh_excitation

FS = 20_000.0


# ---------------------------------------------------------------- result 1: tonal fixed point

@pytest.mark.parametrize("phi_deg", [-85.0, -60.0, -20.0, 0.0, 30.0, 75.0, 85.0])
def test_result1_fixed_point_is_minus_d_over_s_whatever_phi(phi_deg):
    """Phasor loop, D = 1: W -> -d/s for any |phi| < 90 deg (to 1e-9 relative)."""
    d, s = 0.7 - 0.2j, 0.9 * np.exp(0.6j)
    shat = abs(s) * 1.3 * np.exp(1j * (np.angle(s) - np.deg2rad(phi_deg)))
    a = 0.2 * phasor_a_max(1, np.deg2rad(phi_deg))
    mu = a / (abs(s) * abs(shat))
    n = int(60 / (a * math.cos(np.deg2rad(phi_deg)))) + 200
    w, e = run_phasor(d, s, shat, 1, mu, n)
    assert abs(w[-1] - (-d / s)) < 1e-9 * abs(d / s)
    assert abs(e[-1]) < 1e-9 * abs(d)


@pytest.mark.parametrize("phi_deg", [-60.0, 0.0, 60.0])
def test_result1_closed_loop_modal_plant_fixed_point_and_noise_floor(phi_deg):
    """Narrowband FxLMS on a 5-mode plant with a phase-perturbed model: the applied force equals
    -D/S (1e-6 relative); with sensor noise (SNR 30 dB) the line residual is at the noise floor:
    below the expected single-bin level of the noise, 10 log10(4 sigma^2/N), + 6 dB."""
    dp = discretize(synthetic_plant(n_modes=5, f_max_hz=3000.0, seed=0), FS)
    exc = mesh_excitation(FS, 0.8, mesh_hz=300.0)
    cfg = FxLMSConfig(model=SecondaryPathModel(kind="perturbed", phase_error_deg=phi_deg))
    r = run(dp, exc, cfg)
    s = sec(dp, [300.0], 1)[0] * np.exp(2j * np.pi * 300.0 / FS)  # f -> e path
    f_req = -prim(dp, [300.0])[0] * 10e-6 / s
    f = r.force_amp_n[0] * np.exp(1j * r.force_phase_rad[0])
    assert abs(f / f_req - 1) < 1e-6
    rn = run(dp, exc, cfg, snr_err_db=30.0, seed=1)
    sigma2 = rn.rms_uncontrolled_m_s2 ** 2 / 1e3
    nw = tail_window(len(rn.tail_e), FS, 300.0)
    floor_db = 10 * np.log10(4 * sigma2 / nw)
    assert rn.residual_db[0] < floor_db + 6.0
    assert rn.attenuation_db[0] > 30.0


# ---------------------------------------------------------------- result 2: the 90 degree rule

@pytest.mark.parametrize("phi_deg", [91.0, 100.0, 135.0, -95.0, 179.0])
def test_result2_diverges_beyond_90_deg_at_any_mu(phi_deg):
    phi = np.deg2rad(phi_deg)
    for a in (1e-5, 1e-3, 1e-1):
        assert phasor_root_radius(1, a, phi) > 1.0
    assert phasor_a_max(1, phi) == 0.0
    s = 1.0 + 0j
    shat = np.exp(-1j * phi)
    w, _ = run_phasor(1.0, s, shat, 1, 1e-3, 40000)
    assert abs(w[-1]) > 10 * abs(w[100])  # growing: |W| rises without bound


def test_result2_convergence_rate_scales_with_cos_phi():
    """Small a = 1e-3: the decay rate of |W - W_opt| per sample equals a cos(phi) to 1 %
    (the exact dominant root agrees with the simulation to 1e-6)."""
    a, D = 1e-3, 1
    rates = {}
    for phi_deg in (0.0, 30.0, 60.0, 80.0):
        phi = np.deg2rad(phi_deg)
        w, _ = run_phasor(1.0, 1.0, np.exp(-1j * phi), D, a, 3000)
        err = np.abs(w + 1.0)
        rate = -(np.log(err[2500]) - np.log(err[1500])) / 1000
        exact = -np.log(phasor_root_radius(D, a, phi))
        assert abs(rate - exact) < 1e-6
        rates[phi_deg] = rate
        assert abs(rate / (a * np.cos(phi)) - 1) < 0.01
    assert abs(rates[60.0] / rates[0.0] - 0.5) < 0.005


# ---------------------------------------------------------------- result 3: the delay bound

@pytest.mark.parametrize("D", [0, 1, 2, 3, 5, 10])
def test_result3_phasor_delay_bound_exact(D):
    a_max = 2 * math.sin(math.pi / (2 * (2 * D + 1)))
    assert phasor_a_max(D) == a_max
    assert abs(phasor_root_radius(D, a_max) - 1.0) < 1e-9
    assert phasor_root_radius(D, 0.999 * a_max) < 1.0 < phasor_root_radius(D, 1.001 * a_max)
    # simulation of the phasor loop at +-2 % of the bound
    n = 20000
    w_in, _ = run_phasor(1.0, 1.0, 1.0, D, 0.98 * a_max, n)
    w_out, _ = run_phasor(1.0, 1.0, 1.0, D, 1.02 * a_max, n)
    assert abs(w_in[-1] + 1.0) < 1e-3
    assert not (abs(w_out[-1] + 1.0) < 1.0)  # grows (or overflows to inf/nan)


def _real_form_boundary(D, omega, n=12000):
    """Largest mu (bisection, 0.5 %) for which the real two-weight form on a pure delay D converges
    (the error is at round-off or still decays between samples 2000-4000 and the last 2000 of 12000)."""
    k = np.arange(n)
    c, sn = np.cos(omega * k)[None], np.sin(omega * k)[None]
    d = np.cos(omega * k + 0.3)
    s = np.zeros(D + 1)
    s[D] = 1.0
    g = np.exp(-1j * omega * D)

    def ok(mu):
        e, *_ = run_narrowband(c, sn, d, s, [g], mu)
        with np.errstate(over="ignore", invalid="ignore"):
            late, early = np.mean(e[-2000:] ** 2), np.mean(e[2000:4000] ** 2)
            return bool(np.all(np.isfinite(e)) and (late < 1e-20 or late < early))

    lo, hi = 0.1 * phasor_a_max(D), 8 * phasor_a_max(D)
    while hi / lo > 1.005:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def test_result3_real_two_weight_form_vs_phasor_and_exact_lti():
    """The real form adapts with a = mu A^2|S||Shat|/2 (A = 1), so the phasor model predicts
    mu_max = 2 a_max(D). It holds only when adaptation is slow compared with 2 w_m, and then only
    roughly (the 2w term's phase 2wD matters): D = 10, w = 0.5 rad/sample: within 5 %; w = 0.05:
    more than 20 % below. The exact LTI (notch-filter) model of the real form, used by
    ``avc.engine.bounds.stability_bound``, matches the simulated boundary to 1 % at both."""
    D = 10
    pure_delay = gain_arrays(1.0)
    for om, phasor_tol in ((0.5, 0.05), (0.05, None)):
        mu_sim = _real_form_boundary(D, om)
        ratio = mu_sim / (2 * phasor_a_max(D))
        if phasor_tol is None:
            assert ratio < 0.8
        else:
            assert abs(ratio - 1) < phasor_tol
        mu_lti = exact_mu_max(pure_delay, [om], [np.exp(-1j * om * D)], D)
        assert abs(mu_sim / mu_lti - 1) < 0.01


# ---------------------------------------------------------------- result 4: leakage

@pytest.mark.parametrize("beta", [0.0, 0.1, 0.5, 2.0])
def test_result4_leakage_ratio(beta):
    """Phasor: |W_b|/|W_opt| = 1/(1 + beta/(A^2|S|^2)) to 1e-9. Real two-weight form (cos/sin of
    amplitude A = 1, mean square 1/2): 1/(1 + 2 beta/(A^2|S|^2)) to 1e-3 with mu = 1.25e-3 (the
    averaging error is O(mu): 4e-3 at mu = 0.02)."""
    s = 0.8 * np.exp(0.4j)
    w, _ = run_phasor(0.5, s, s, 1, 0.05, 20000, leak=beta)
    assert abs(abs(w[-1]) / abs(0.5 / s) - leakage_ratio(beta, 1.0, abs(s), form="phasor")) < 1e-9
    om = 2 * np.pi / 40  # 40 samples per period
    n = 40 * 3000
    k = np.arange(n)
    c, sn = np.cos(om * k)[None], np.sin(om * k)[None]
    d = 0.5 * np.cos(om * k + 0.2)
    fir = np.array([0.0, abs(s)])  # gain |S| and one sample delay
    g = abs(s) * np.exp(-1j * om)
    mu = 1.25e-3
    e, u, a, b = run_narrowband(c, sn, d, fir, [g], mu, leak=beta)
    U = 2 / 400 * np.sum(u[-400:] * np.exp(-1j * om * k[-400:]))
    u_opt = 0.5 * np.exp(0.2j) / (abs(s) * np.exp(-1j * om))
    assert abs(abs(U) / abs(u_opt) - leakage_ratio(beta, 1.0, abs(s), form="narrowband")) < 1e-3


# ---------------------------------------------------------------- result 5: misadjustment

@pytest.mark.parametrize("x", [0.05, 0.1])
def test_result5_lms_misadjustment(x):
    """White unit reference, L = 16, S = Shat = 1, d = h*x + n: excess MSE / sigma_n^2 equals
    M = (mu trR/2)/(1 - mu trR/2) within 10 % (6 seeds x 40000 samples after 4000 of convergence)."""
    L, n = 16, 44000
    mu = 2 * x / L
    h = np.random.default_rng(99).standard_normal(L) * 0.5
    exc = []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        xr = rng.standard_normal(n)
        noise = rng.standard_normal(n)
        d = np.convolve(xr, h)[:n] + noise
        e, _, _ = run_fir_fxlms(xr, d, [1.0], [1.0], L, mu)
        exc.append(np.mean((e[4000:] - noise[4000:]) ** 2))
    m = np.mean(exc)
    assert abs(m / lms_misadjustment(mu, L) - 1) < 0.10


# ---------------------------------------------------------------- result 6: noise (Eqs. 20-21)

def _wiener_case(snr_r_db, snr_e_db, seeds=3, n=60000, L=8):
    p = np.array([0.0, 0.0, 0.8, -0.4, 0.2])
    s = np.array([0.0, 1.0])
    w_opt = -np.concatenate([p[1:], np.zeros(L - 4)])  # -P/S, S = z^-1
    s_m1 = 10 ** (-snr_r_db / 10)
    d_pow = float(p @ p)
    s_m2 = d_pow * 10 ** (-snr_e_db / 10)
    mu = 0.02 / (L * (1 + s_m1))
    res, ws = [], []
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        te = rng.standard_normal(n)
        x = te + math.sqrt(s_m1) * rng.standard_normal(n)
        d = np.convolve(te, p)[:n]
        m2 = math.sqrt(s_m2) * rng.standard_normal(n)
        e, _, w = run_fir_fxlms(x, d, s, s, L, mu, m2=m2)
        res.append(np.mean(e[n // 3:] ** 2))
        ws.append(w)
    eq21 = s_m2 + d_pow * (1 - 1 / (1 + s_m1))  # S_yy = S_m2 + |H|^2 (S_ee - |S_re|^2/(S_rr + S_m1))
    return np.mean(res), eq21, np.mean(ws, axis=0), w_opt, 1 / (1 + s_m1), d_pow


@pytest.mark.parametrize("snr_r_db", [0.0, 10.0, 20.0])
def test_result6_reference_noise_biases_w_and_limits_attenuation(snr_r_db):
    """Broadband reference (TE + m1), Wiener case: W = W_opt S_rr/(S_rr + S_m1) (3 %), the residual
    matches Eq. 21 within 1.5 dB, and the attenuation is 10 log10(1 + SNR_r) within 1.5 dB."""
    res, eq21, w, w_opt, shrink, d_pow = _wiener_case(snr_r_db, 60.0)
    assert np.max(np.abs(w - shrink * w_opt)) < 0.03 * np.max(np.abs(w_opt))
    assert abs(10 * np.log10(res / eq21)) < 1.5
    snr = 10 ** (snr_r_db / 10)
    assert abs(10 * np.log10(d_pow / res) - 10 * np.log10(1 + snr)) < 1.5


def test_result6_sensor_noise_does_not_bias_w():
    """Sensor noise only (SNR_e = 10 dB): W = W_opt within 3 %, residual = S_m2 within 1.5 dB."""
    res, eq21, w, w_opt, shrink, _ = _wiener_case(200.0, 10.0)
    assert np.max(np.abs(w - w_opt)) < 0.03 * np.max(np.abs(w_opt))
    assert abs(10 * np.log10(res / eq21)) < 1.5


def test_result6_tonal_gain_model_is_not_biased_by_white_reference_noise():
    """Narrowband loop on the modal plant with white reference noise in both channels (SNR_r = 10 dB)
    and Shat a complex gain: the noise reaches the error only through the delayed S, so it is
    uncorrelated with r_hat at the same sample and does NOT shrink W (Eq. 20's bias needs the noise
    to pass the same filter in both paths, as in the broadband Wiener test). The line attenuation is
    then far beyond the coherence limit 10 log10(1 + SNR_r) = 10.4 dB (here > 30 dB)."""
    dp = discretize(synthetic_plant(n_modes=5, f_max_hz=3000.0, seed=0), FS)
    exc = mesh_excitation(FS, 1.0, mesh_hz=300.0)
    r = run(dp, exc, FxLMSConfig(mu_fraction=0.05), snr_ref_db=10.0, seed=2)
    assert r.attenuation_db[0] > 10 * np.log10(11.0) + 20.0
