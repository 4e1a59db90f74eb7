"""Broadband FIR FxLMS (issue 23): the kernel against the textbook loop, the exact model's filtered
reference against the plant's path, the converged run against the Wiener optimum and the coherence limit,
and the FIR form on a tone against the narrowband form and -P/S."""
import math

import control
import numpy as np
import pytest
from scipy import signal

import avc
from avc.engine.arrays import loop_arrays
from avc.engine.filtered import filtered_reference, modal_filter
from avc.engine.limits import coherence_limit_db, wiener_optimum
from avc.reference import modal_filter_reference, textbook_fxlms

FS = 20_000.0


def _two_mode_ss(n_act=1, n_out=1):
    """Two modes (120 and 410 Hz, zeta 0.04); inputs [disturbance, actuators...]; outputs displacement-like."""
    w1, w2, z = 2 * np.pi * 120.0, 2 * np.pi * 410.0, 0.04
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag([w1 ** 2, w2 ** 2]), -np.diag([2 * z * w1, 2 * z * w2])]])
    B = np.array([[0, 0, 0], [0, 0, 0], [1.0, 0.3, 0.8], [0.4, 1.0, -0.5]])[:, :1 + n_act]
    C = (np.array([[1.0, -0.7, 0.0, 0.0], [0.5, 1.0, 0.0, 0.0]]) * 1e3)[:n_out]
    return control.ss(A, B, C, np.zeros((n_out, 1 + n_act)))


def _plant(sys_c, n_act, n_out):
    return avc.Plant.from_statespace(sys_c, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=list(range(1, 1 + n_act)),
                                     error_outputs=list(range(n_out)))


def _fast_ss():
    """Two well-damped modes (1.5 and 4 kHz, zeta 0.3) read as acceleration (a feedthrough): short paths,
    so the FIR loop and a Welch coherence both see the whole response."""
    w, z = 2 * np.pi * np.array([1500.0, 4000.0]), 0.3
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag(w ** 2), -np.diag(2 * z * w)]])
    B = np.array([[0, 0], [0, 0], [1.0, 0.6], [0.5, 1.0]])
    C = np.array([[1.0, -0.7]]) @ np.hstack([-np.diag(w ** 2), -np.diag(2 * z * w)])
    return control.ss(A, B, C, np.array([[1.0, -0.7]]) @ B[2:])


def _delayed(x, m):
    return np.concatenate([np.zeros(m), x[:-m]])


@pytest.mark.parametrize("shape, opts", [((1, 1), {}), ((2, 2), {}), ((2, 1), {}), ((1, 2), {}),
                                         ((1, 1), {"normalized": True}), ((2, 2), {"leak": 3e-6}),
                                         ((1, 1), {"delay_samples": 3})])
def test_the_run_equals_the_textbook_fxlms(shape, opts):
    """White reference through the primary path, exact model: the fused loop's error and command equal the
    plain-Python textbook FxLMS on python-control's ZOH state space (r_hat = S x by that model, the command
    applied one sample, or delay_samples, after it is computed) within 1e-9 of the peak error (measured
    3e-15 SISO); normalised, leaky, J x K with J != K alike."""
    J, K = shape
    sys_c = _two_mode_ss(J, K)
    p = _plant(sys_c, J, K)
    n = 1500
    x = np.random.default_rng(1).standard_normal(n)
    run = avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=8, mu_fraction=0.9, **opts)
    assert not run.diverged
    sd = control.c2d(sys_c, 1 / FS, "zoh")
    e, f, w = textbook_fxlms(sd.A, sd.B[:, :1], sd.B[:, 1:], sd.C, sd.D[:, :1], sd.D[:, 1:], x, x[:, None], 8, run.mu,
                             delay=opts.get("delay_samples", 1), leak=opts.get("leak", 0.0),
                             normalized=opts.get("normalized", False), eps=1e-12)
    peak = np.max(np.abs(e))
    assert np.max(np.abs(run.error - e)) <= 1e-9 * peak
    assert np.max(np.abs(run.command - f)) <= 1e-9 * np.max(np.abs(f))
    assert np.max(np.abs(run.weights - w)) <= 1e-9 * np.max(np.abs(w))
    # not a trivial run: the control moved the error by more than a percent of its peak
    assert np.max(np.abs(run.error - run.uncontrolled_error)) > 1e-2 * peak


def test_a_model_plant_filters_the_reference_by_its_own_recursion():
    """model = another Plant (the actuator's gain 20 % high, one mode 3 % off): the run equals the
    textbook loop whose filtered reference comes from that model's ZOH state space (1e-9 of the peak)."""
    sys_c = _two_mode_ss()
    A = np.array(sys_c.A)
    A[2, 0] *= 1.03 ** 2                                      # the first mode 3 % higher
    B = np.array(sys_c.B)
    B[:, 1] *= 1.2
    sys_m = control.ss(A, B, sys_c.C, sys_c.D)
    p, pm = _plant(sys_c, 1, 1), _plant(sys_m, 1, 1)
    n = 1500
    x = np.random.default_rng(11).standard_normal(n)
    run = avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=8, model=pm)
    assert run.limits.model == "plant" and not run.diverged
    sd, sm = control.c2d(sys_c, 1 / FS, "zoh"), control.c2d(sys_m, 1 / FS, "zoh")
    e, f, w = textbook_fxlms(sd.A, sd.B[:, :1], sd.B[:, 1:], sd.C, sd.D[:, :1], sd.D[:, 1:], x, x[:, None], 8, run.mu,
                             eps=1e-12, model=(sm.A, sm.B[:, 1:], sm.C, sm.D[:, 1:]))
    assert np.max(np.abs(run.error - e)) <= 1e-9 * np.max(np.abs(e))
    assert np.max(np.abs(run.weights - w)) <= 1e-9 * np.max(np.abs(w))


def test_the_exact_filtered_reference_is_the_path_applied_to_the_reference():
    """r_hat_kj = S_kj x by the modal recursion equals the full-length convolution with the path's impulse
    response (z^{-D_c} H, nothing truncated inside the record) within 1e-12 of its peak, per pair; and the
    numba recursion equals its plain-Python twin."""
    p = _plant(_two_mode_ss(2, 2), 2, 2)
    n, dc = 3000, 2
    x = np.random.default_rng(2).standard_normal(n)
    arrays = loop_arrays(p)
    r = filtered_reference(arrays, x, dc)
    for k in range(2):
        for j in range(2):
            ir = p.impulse_response(n, p.actuator_inputs[j], p.error_outputs[k], dc)
            want = np.convolve(x, ir)[:n]
            assert np.max(np.abs(r[k, j] - want)) <= 1e-12 * np.max(np.abs(want))
    twin = modal_filter_reference(arrays.a, arrays.bu, arrays.ce, arrays.deu, x[:300], dc)
    fast = modal_filter(arrays.a, arrays.bu, arrays.ce, arrays.deu, x[:300], dc)
    assert np.max(np.abs(fast - twin)) <= 1e-13 * np.max(np.abs(twin))


def test_long_run_small_mu_reaches_the_wiener_optimum():
    """White reference, d = P x(n - 2), exact model, mu = 0.1 of the bound, 1e5 samples: the converged
    attenuation (Welch, last fifth) within 1 dB of the 16-tap causal Wiener optimum on the same tail
    (measured 15.3 against 16.0 dB; the disturbance's two samples of lead over the path's one-sample
    computation delay and feedthrough leave the optimum finite)."""
    p = _plant(_fast_ss(), 1, 1)
    n = 100_000
    x = np.random.default_rng(3).standard_normal(n)
    run = avc.fxlms(p, reference=x, disturbance=_delayed(x, 2), form="fir", taps=16, mu_fraction=0.1)
    lim = run.limits
    assert not run.diverged and lim.wiener_attenuation_db > 10.0
    assert abs(lim.attenuation_db[0] - lim.wiener_attenuation_db) < 1.0, lim
    # look-ahead can only help the Wiener filter
    assert lim.wiener_lookahead_attenuation_db >= lim.wiener_attenuation_db - 1e-9


def test_a_noisy_reference_stops_at_the_coherence_limit():
    """Reference = x + white noise at SNR 10 dB (d = P x(n - 3), which the clean reference would cancel by
    29 dB): the attenuation is at or below the coherence
    limit 10 log10(1 + SNR) = 10.41 dB (0.1 dB for the estimate's scatter) and within 2 dB of the Wiener
    optimum on the noisy reference; the Welch estimate of the limit is within 0.5 dB of the closed form."""
    p = _plant(_fast_ss(), 1, 1)
    n = 200_000
    rng = np.random.default_rng(4)
    x = rng.standard_normal(n)
    snr = 10.0
    xr = x + rng.standard_normal(n) / math.sqrt(snr)
    run = avc.fxlms(p, reference=xr, disturbance=_delayed(x, 3), form="fir", taps=16, mu_fraction=0.1)
    lim = run.limits
    closed = 10 * math.log10(1 + snr)
    assert lim.attenuation_db[0] <= closed + 0.1
    assert abs(lim.attenuation_db[0] - lim.wiener_attenuation_db) < 2.0, lim
    assert abs(lim.coherence_limit_db - closed) < 0.5, lim
    assert lim.wiener_attenuation_db <= closed + 0.1


def test_wiener_optimum_recovers_a_known_filter():
    """d = -(r * h) exactly, h of 6 taps: the 8-tap least squares gives w = h (to 1e-10) and no residual."""
    rng = np.random.default_rng(5)
    r = rng.standard_normal((1, 1, 5000))
    h = np.array([0.5, -0.2, 0.1, 0.3, 0.0, -0.05])
    d = -signal.lfilter(h, [1.0], r[0, 0])
    w = wiener_optimum(r, d, 8)
    assert np.max(np.abs(w.weights[0, :6] - h)) < 1e-10 and np.max(np.abs(w.weights[0, 6:])) < 1e-10
    assert w.attenuation_db > 150


def test_wiener_optimum_recovers_known_filters_multichannel():
    """J = 2 actuators, K = 3 sensors: d_k = -sum_j r_kj * h_j exactly; the 6-tap least squares gives
    every h_j (to 1e-10); with L/2 look-ahead taps the causal part is the same filter."""
    rng = np.random.default_rng(10)
    r = rng.standard_normal((3, 2, 6000))
    h = rng.standard_normal((2, 6))
    d = -np.stack([sum(signal.lfilter(h[j], [1.0], r[k, j]) for j in range(2)) for k in range(3)], axis=1)
    w = wiener_optimum(r, d, 6)
    assert np.max(np.abs(w.weights - h)) < 1e-10 and w.attenuation_db > 150
    ahead = wiener_optimum(r, d, 6, lookahead=3)
    assert np.max(np.abs(ahead.weights[:, 3:] - h)) < 1e-10 and np.max(np.abs(ahead.weights[:, :3])) < 1e-10


def test_coherence_limit_of_a_noisy_white_reference():
    """x white, d = x + noise at SNR: 10 log10(1 + SNR) within 0.3 dB (a memoryless path: no window bias;
    measured 0.17 dB high, the bias of about 31 averages)."""
    rng = np.random.default_rng(6)
    x = rng.standard_normal(200_000)
    d = x + rng.standard_normal(len(x)) / math.sqrt(10.0)
    assert abs(coherence_limit_db(x, d, FS) - 10 * math.log10(11.0)) < 0.3


def test_on_a_tone_the_fir_form_equals_the_narrowband_form_and_minus_p_over_s():
    """A 230 Hz tone, the exact model: the converged command's line from the FIR form equals the narrowband
    form's and the closed form -P/S within 1e-6 (relative)."""
    p = _plant(_two_mode_ss(), 1, 1)
    f0 = 230.0
    n = 80_000
    d = np.cos(2 * np.pi * f0 * np.arange(n) / FS)
    H = p.frequency_response([f0])[0]
    want = -H[0, 0] / H[0, 1]

    def line(u):
        t = np.arange(n)[-4000:]
        return 2.0 / 4000 * np.sum(u[-4000:] * np.exp(-2j * np.pi * f0 * t / FS))

    fir = avc.fxlms(p, disturbance=d, form="fir", frequencies_hz=[f0], taps=16, mu_fraction=0.9)
    nb = avc.fxlms(p, disturbance=d, form="narrowband", frequencies_hz=[f0])
    u_fir, u_nb = line(fir.command[:, 0]), line(nb.command[:, 0])
    assert abs(u_fir / want - 1) < 1e-6, (u_fir, want)
    assert abs(u_nb / want - 1) < 1e-6, (u_nb, want)
    assert abs(u_fir / u_nb - 1) < 1e-6


def test_band_figures_and_refusals():
    """A band gives its figures (the band's attenuation differs from the whole band's); a broadband run
    without a reference, per-line gains, or a bad band are refused naming the parameter."""
    p = _plant(_fast_ss(), 1, 1)
    n = 20_000
    x = np.random.default_rng(7).standard_normal(n)
    run = avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=8, band_hz=(100.0, 2000.0))
    lim = run.limits
    assert lim.band_hz == (100.0, 2000.0) and lim.band_attenuation_db is not None
    assert lim.band_coherence_limit_db is not None and lim.band_wiener_attenuation_db is not None
    assert "Wiener" in run.verdict and run.to_json()
    bad = avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=8, mu=20 * run.mu_max, check_stability=False)
    assert bad.diverged and bad.attenuation_db == [None] and "diverged" in bad.verdict and bad.to_json()
    with pytest.raises(avc.StabilityError):
        avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=8, mu=2 * run.mu_max)
    with pytest.raises(avc.InputError) as e:
        avc.fxlms(p, disturbance=x, form="fir", taps=8)
    assert e.value.parameter == "reference"
    with pytest.raises(avc.InputError) as e:
        avc.fxlms(p, reference=x, disturbance=x, form="fir", model=np.ones((1, 1, 1), complex))
    assert e.value.parameter == "model"
    with pytest.raises(avc.InputError) as e:
        avc.fxlms(p, reference=x, disturbance=x, form="fir", band_hz=(300.0, 100.0))
    assert e.value.parameter == "band_hz"


def test_truncated_model_is_its_own_name():
    """model='fir' truncates the impulse response to model_taps: at 4 taps on the two-mode plant (whose
    response rings for hundreds of samples) it converges less far than the exact model (same mu)."""
    p = _plant(_two_mode_ss(), 1, 1)
    n = 40_000
    x = np.random.default_rng(8).standard_normal(n)
    ex = avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=16)
    tr = avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=16, model="fir", model_taps=4, mu=ex.mu)
    assert "4 taps" in tr.limits.model and ex.limits.model == "exact"
    assert not np.allclose(tr.error, ex.error)


def test_the_broadband_figure_marks_the_levels():
    """The figure's spectra panel: the uncontrolled PSD, the controlled one, and the Wiener and coherence
    levels exactly the uncontrolled one lowered by their figures; the time panel the blocks' attenuation."""
    from avc.report.broadband import broadband_figure

    p = _plant(_fast_ss(), 1, 1)
    x = np.random.default_rng(9).standard_normal(20_000)
    run = avc.fxlms(p, reference=x, disturbance=_delayed(x, 2), form="fir", taps=8, band_hz=(100.0, 2000.0))
    fig = broadband_figure(run)
    ax_s, ax_t = fig.axes
    unc, ctl, wie, coh = (ln.get_ydata() for ln in ax_s.lines)
    lim = run.limits
    assert np.allclose(unc - wie, lim.wiener_attenuation_db) and np.allclose(unc - coh, lim.coherence_limit_db)
    assert np.mean(ctl) < np.mean(unc)
    att = ax_t.lines[0].get_ydata()
    assert len(att) == len(lim.lc_t_s) and att[-1] > 3.0
    assert "(error unit)²/Hz" in ax_s.get_ylabel() and "measured error" in ax_t.get_ylabel()
    assert "(m/s^2)²/Hz" in broadband_figure(run, error_unit="m/s^2").axes[0].get_ylabel()
