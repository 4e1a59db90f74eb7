"""The closed loop: numba kernel vs plain-Python reference, open loop vs scipy, metrics, guards."""
import math

import numpy as np
import pytest

from loop_helpers import prim, run, sec
from avc.errors import InputError, StabilityError
from controllers.fxlms import FxLMSConfig, SecondaryPathModel
from plant.discrete import discretize, synthetic_plant
from plant.excitation import mesh_excitation

FS = 20_000.0


@pytest.fixture(scope="module")
def dp():
    return discretize(synthetic_plant(n_modes=5, f_max_hz=3000.0, seed=0), FS)


def test_converged_force_equals_required_force_and_residual_vanishes(dp):
    exc = mesh_excitation(FS, 0.6, mesh_hz=300.0)
    r = run(dp, exc, FxLMSConfig(form="narrowband"))
    s = sec(dp, [300.0], 1)[0]
    d = prim(dp, [300.0])[0] * 10e-6
    f_req = -d / s
    assert r.delay_samples == 1 and not r.diverged
    assert abs(r.force_amp_n[0] - abs(f_req)) < 1e-6 * abs(f_req)
    # phase of the applied force f = u delayed by one sample
    assert abs(np.angle(np.exp(1j * r.force_phase_rad[0]) / (f_req * np.exp(-2j * np.pi * 300.0 / FS)))) < 1e-6
    assert r.attenuation_db[0] > 100.0
    assert r.converged_s is not None and r.converged_s < 0.4
    assert all(math.isfinite(x) for x in r.residual_db + r.uncontrolled_db)


def test_same_seed_same_result_other_seed_differs(dp):
    exc = mesh_excitation(FS, 0.2, mesh_hz=500.0)
    cfg = FxLMSConfig(form="fir", taps=16)
    r1 = run(dp, exc, cfg, snr_ref_db=20, snr_err_db=20, seed=3)
    r2 = run(dp, exc, cfg, snr_ref_db=20, snr_err_db=20, seed=3)
    r3 = run(dp, exc, cfg, snr_ref_db=20, snr_err_db=20, seed=4)
    assert np.array_equal(r1.tail_e, r2.tail_e) and r1.metrics() == r2.metrics()
    assert not np.array_equal(r1.tail_e, r3.tail_e)


def test_divergence_is_reported_without_nan(dp):
    exc = mesh_excitation(FS, 0.5, mesh_hz=300.0)
    cfg = FxLMSConfig(form="narrowband", mu=0.05, model=SecondaryPathModel(kind="perturbed", phase_error_deg=120.0))
    with pytest.raises(StabilityError, match="90"):
        run(dp, exc, cfg)
    r = run(dp, exc, cfg, check_stability=False)
    assert r.diverged and r.verdict.startswith("diverged at t = ") and 0 < r.diverged_at_s < 0.5
    m = r.metrics()
    for k, v in m.items():
        for x in (v if isinstance(v, (list, tuple)) else [v]):
            assert not (isinstance(x, float) and math.isnan(x)), k
    assert np.all(np.isfinite(r.e_dec)) and np.all(np.isfinite(r.lc_db))


def test_exact_bound_separates_stable_from_unstable(dp):
    """The LTI notch-filter bound: 0.9 mu_max converges, 1.1 mu_max diverges (0.6 s run)."""
    exc = mesh_excitation(FS, 0.6, mesh_hz=300.0)
    from avc.engine.arrays import loop_arrays
    from avc.engine.bounds import stability_bound
    from loop_helpers import loop_plant

    pl = loop_plant(dp)
    b = stability_bound(pl, loop_arrays(pl, ['actuator_disp']), FxLMSConfig(), 300.0, 1)
    assert b.mu_max < b.mu_max_phasor  # the gain-plus-delay rule is optimistic on a resonant plant
    ok = run(dp, exc, FxLMSConfig(mu=0.9 * b.mu_max))
    assert not ok.diverged and ok.attenuation_db[0] > 20.0
    with pytest.raises(StabilityError, match="mu_max"):
        run(dp, exc, FxLMSConfig(mu=1.1 * b.mu_max))
    bad = run(dp, exc, FxLMSConfig(mu=1.1 * b.mu_max), check_stability=False)
    growth = bad.lc_db[-5:].mean() - bad.lc_db[20:25].mean()
    assert bad.diverged or growth > 3.0


def test_saturation_limits_the_force(dp):
    exc = mesh_excitation(FS, 0.3, mesh_hz=300.0)
    r = run(dp, exc, FxLMSConfig(), f_sat_n=20.0)
    assert r.saturated and r.force_peak_n <= 20.0 + 1e-12
    assert r.attenuation_db[0] < 20.0  # the required ~84 N cannot be delivered


@pytest.mark.parametrize("kw,match", [
    (dict(delay_samples=0), "delay_samples"), (dict(snr_err_db=float("nan")), "snr_err_db"),
    (dict(f_sat_n=0.0), "f_sat_n"), (dict(leaks=[-1.0]), "leaks"), (dict(leaks=[0.1, 0.2]), "leaks"),
    (dict(v_window_v=(5.0, -5.0), k_p_n_per_m=4e8, d33_m_per_v=1.7e-8), "v_window_v"),
    (dict(initial_weights=np.ones(3)), "initial_weights"),
])
def test_bad_run_arguments(dp, kw, match):
    exc = mesh_excitation(FS, 0.05, mesh_hz=300.0)
    with pytest.raises(InputError, match=match):
        run(dp, exc, FxLMSConfig(), **kw)


def test_bad_config_becomes_input_error(dp):
    exc = mesh_excitation(FS, 0.05, mesh_hz=300.0)
    with pytest.raises(InputError, match="form"):
        run(dp, exc, FxLMSConfig(form="iir"))
    with pytest.raises(InputError, match="mu"):
        run(dp, exc, FxLMSConfig(mu=-1.0))


@pytest.mark.parametrize("kind,tol", [("identified", 0.1)])
def test_identified_models_converge(kind, tol):
    """Offline NLMS identification (probe 20 dB above the disturbance, 0.2 s) gives Shat within
    10 % of S at the line (measured 4 %). The online model: test_online_model_is_biased_by_the_loops_notch."""
    dp = discretize(synthetic_plant(n_modes=4, f_max_hz=6000.0, f_min_hz=1000.0, zeta=0.1, seed=0), FS)
    exc = mesh_excitation(FS, 0.6, mesh_hz=1500.0)
    cfg = FxLMSConfig(form="narrowband", model=SecondaryPathModel(kind=kind, fir_taps=128, id_duration_s=0.2))
    r = run(dp, exc, cfg)
    assert not r.diverged and r.attenuation_db[0] > 30.0
    s = sec(dp, [1500.0], 1)[0]
    from controllers.fxlms import fir_response
    g = fir_response(r.shat[0, 0], [2 * np.pi * 1500.0 / FS])[0]
    assert abs(g / s - 1) < tol
    assert abs(np.angle(g / s)) < np.deg2rad(30.0)


def _online_gain(mu_scale, duration_s, online_mu=0.005):
    dp = discretize(synthetic_plant(n_modes=4, f_max_hz=6000.0, f_min_hz=1000.0, zeta=0.1, seed=0), FS)
    model = SecondaryPathModel(kind="online", fir_taps=128, id_duration_s=0.2, online_mu=online_mu)
    exc = mesh_excitation(FS, duration_s, mesh_hz=1500.0)
    mu = None
    if mu_scale != 1.0:
        mu = mu_scale * run(dp, mesh_excitation(FS, 0.3, mesh_hz=1500.0),
                            FxLMSConfig(form="narrowband", model=model)).mu
    r = run(dp, exc, FxLMSConfig(form="narrowband", mu=mu, model=model))
    from controllers.fxlms import fir_response
    g = fir_response(r.shat[0, 0], [2 * np.pi * 1500.0 / FS])[0]
    return r, g / sec(dp, [1500.0], 1)[0]


def test_online_model_is_biased_by_the_loops_notch():
    """Why the online (Eriksson) model is ~60 % off at the line: the control update uses the full error
    e, which contains the auxiliary noise's response S v, so the converged narrowband loop (a feedback
    notch at the line) cancels v's own line component: the path the online LMS identifies is S times
    the loop's sensitivity, zero at the line, and the 128-tap FIR (resolution fs/128 = 156 Hz) fits a
    notch of the loop's bandwidth as a dip. That is the method (Eriksson & Allie 1989), not drift or a
    bug: the biased value is where the online LMS converges, at a rate set by its own step. Asserted:
    * with online_mu = id_mu = 0.05, at 0.6 s, |Shat/S| in 0.30 .. 0.55 (measured 0.418), phase within
      15 deg (measured -5.3 deg), > 30 dB attenuation;
    * with the default online_mu = 0.005 it gets there 10x later: at 2.4 s in the same band (measured
      0.418), while at 0.6 s it is still 0.2 or more closer to S (measured 0.771) — the old loop used
      id_mu during control too, so online_mu had no effect and both runs were the same;
    * at 0.1 mu (a narrower notch) within 0.2 of S (measured 0.841 with online_mu 0.05)."""
    r, x = _online_gain(1.0, 0.6, online_mu=0.05)
    assert not r.diverged and r.attenuation_db[0] > 30.0
    assert 0.30 < abs(x) < 0.55 and abs(np.angle(x)) < np.deg2rad(15.0), x
    r_d, x_d = _online_gain(1.0, 0.6)
    assert abs(x_d) > abs(x) + 0.2, (x_d, x)
    r_l, x_l = _online_gain(1.0, 2.4)
    assert 0.30 < abs(x_l) < 0.55, x_l
    r_slow, x_slow = _online_gain(0.1, 0.6, online_mu=0.05)
    assert not r_slow.diverged and r_slow.attenuation_db[0] > 30.0
    assert abs(x_slow - 1) < 0.2 and abs(x_slow) > abs(x) + 0.3, x_slow


# ---------------------------------------------------------------- piezo in the time domain

def test_piezo_time_reduces_to_the_paper_when_x_is_only_hrr_f():
    """If x_r = Re(H_rr F e^{j phi}) only, the time-domain V, I, W equal the frequency-domain
    (paper's Eq. 16-19) figures, which equal plant.piezo.piezo_drive (1e-9 relative)."""
    from avc.engine.piezo import piezo_time
    from plant.piezo import piezo_drive

    n, fm = 2000, 500.0
    ph = 2 * np.pi * fm * np.arange(n) / FS  # 40 samples per period, 50 periods
    F = 120.0 * np.exp(0.3j)
    H = 2e-9 * np.exp(-0.7j)
    f_t = np.real(F * np.exp(1j * ph))
    x_t = np.real(H * F * np.exp(1j * ph))
    r = piezo_time(f_t, x_t, ph, [1], fm, [H])
    ref = piezo_drive(2 * np.pi * fm, F, H)
    assert abs(r.voltage_amp_v[0] / abs(ref.voltage_v) - 1) < 1e-9
    assert abs(r.voltage_fd_amp_v[0] / abs(ref.voltage_v) - 1) < 1e-9
    assert abs(r.current_amp_a[0] / abs(ref.current_a) - 1) < 1e-9
    assert abs(r.power_va[0] / ref.power_va - 1) < 1e-9
    assert abs(r.td_vs_fd_db[0]) < 1e-8
    assert r.within_limits


def test_piezo_limits_are_checked():
    from avc.engine.piezo import piezo_time

    n, fm = 400, 500.0
    ph = 2 * np.pi * fm * np.arange(n) / FS
    f_t = 8000.0 * np.cos(ph)  # 8 kN needs 8000/(K_p d33) = 1176 V: beyond +-500 V
    r = piezo_time(f_t, np.zeros(n), ph, [1], fm, [1e-9])
    assert not r.within_voltage and not r.within_limits and "500 V" in r.verdict
    assert abs(r.v_swing_v - 8000.0 / (4e8 * 1.7e-8)) < 1e-6 * r.v_swing_v
    r2 = piezo_time(np.zeros(n), 20e-6 * np.cos(ph), ph, [1], fm, [1e-9])
    assert not r2.within_stroke and "um" in r2.verdict
    with pytest.raises(InputError, match="h_rr"):
        piezo_time(f_t, np.zeros(n), ph, [1, 2], fm, [1e-9])


def test_piezo_time_from_closed_loop_matches_phasor_prediction():
    """Closed loop: V_h = (F_h + K_p X_h)/(K_p d33) with X_h the total actuator displacement
    predicted in the frequency domain, X = H_r,te e + H_rr F (discrete FRFs: the exact tone response for
    the continuous TE, the ZOH response for the held actuator command), to 1e-6."""
    from avc.engine.piezo import piezo_from_result
    from plant.discrete import tone_response

    # no rigid mode here: its start-up drift (a ramp) would leak into the line of x_r
    dp = discretize(synthetic_plant(n_modes=5, f_max_hz=3000.0, seed=0, rigid=False), FS)
    fm = 300.0
    r = run(dp, mesh_excitation(FS, 0.6, mesh_hz=fm), FxLMSConfig())
    hd = dp.frequency_response([fm], "disp")[0]
    ht = tone_response(dp, [fm], "disp")[0]
    Fh = r.force_amp_n[0] * np.exp(1j * r.force_phase_rad[0])
    X = ht[1, 0] * 10e-6 + hd[1, 1] * Fh
    V = (Fh + 4e8 * X) / (4e8 * 1.7e-8)
    pz = piezo_from_result(r, [hd[1, 1]])
    assert abs(pz.voltage_amp_v[0] / abs(V) - 1) < 1e-6


# ---------------------------------------------------------------- rotor plant: time domain vs frequency domain

@pytest.fixture(scope="module")
def scn():
    from avc.scenario import load_scenario

    return load_scenario()


@pytest.mark.parametrize("concept", ["c1_torque", "c1_force", "c2", "c3", "c4"])
def test_converged_force_equals_frequency_domain_required_force(scn, concept):
    """The steady actuator force of the time-domain loop (ZOH, 20 kHz) at a 300 Hz mesh equals the
    frequency-domain F_r = -y_hTE/H_hr within 1 %; with sensor noise (40 dB) the line residual
    falls to the noise floor (below its expected DFT-bin level + 6 dB)."""
    from avc.studies.fxlms import fxlms_case
    from avc.engine.metrics import tail_window as _tail_window
    from avc.studies.frequency import study_on_grid

    fm = 300.0
    study = study_on_grid(scn, [fm], concepts=(concept,))
    f_freq = float(study.force_n(concept)[0])
    js, r = fxlms_case(scn, concept, fm, duration_s=0.8, snr_err_db=40.0, seed=3, keep_result=True)
    assert not js["diverged"] and js["delay_samples"] == 1
    assert abs(js["force_n"][0] / f_freq - 1) < 0.01
    nw = _tail_window(len(r.tail_e), r.fs_hz, fm)
    floor_db = 10 * np.log10(4 * r.rms_uncontrolled_m_s2 ** 2 / 1e4 / nw)
    assert js["residual_db"][0] < floor_db + 6.0
    if concept in ("c3", "c4"):
        assert js["voltage_v"][0] > 0 and js["current_a"][0] > 0 and js["power_va"][0] > 0
    else:
        assert js["voltage_v"] is None


def test_cli_fxlms_json_out_and_errors(tmp_path, capsys):
    import json as _json

    from avc.cli import main

    rc = main(["fxlms", "--concept", "c3", "--duration-s", "0.4", "--json", "--out", str(tmp_path)])
    assert rc == 0
    js = _json.loads(capsys.readouterr().out)
    for k in ("concept", "mesh_hz", "fs_hz", "attenuation_db", "residual_db", "uncontrolled_db", "force_n",
              "voltage_v", "current_a", "power_va", "converged_s", "diverged", "within_limits", "delay_samples"):
        assert k in js
    assert js["attenuation_db"][0] > 60.0
    for f in ("fxlms.json", "fxlms.npz", "learning_curve.png", "signals.png", "spectra.png"):
        assert (tmp_path / f).stat().st_size > 0
    for bad in (["--form", "iir"], ["--taps", "0", "--form", "fir"], ["--mu", "-1"], ["--concept", "c9"],
                ["--model", "magic"], ["--mu", "1e12"], ["--mesh-hz", "nan"]):
        argv = ["fxlms", "--concept", "c3", "--duration-s", "0.1"] + bad
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error" in err


def test_noise_sweep_rows_follow_the_loop_theory_two_sided(scn):
    """c3, 300 Hz, 24 seeds, SNR 0 and 40 dB, against the converged loop's closed form (line_noise_power,
    fxlms.md Eq. 21 with the loop's notch):

    * sensor rows: exact theory (the loop is LTI in m2), so simulated - loop is only the sampling
      spread of a mean of 24 exponential bin powers: inside its 99.9 % interval (-3.1 .. +2.4 dB;
      measured +0.66 dB). The same draws give the realised bin of m2 itself, and T = 1 at the line
      with a notch wider than the bin (loop - eq21 = -0.03 dB) passes that bin to the residual:
      (simulated - loop) - (realised - eq21) within 0.5 dB (measured -0.08 dB). The residual is noise,
      not an unconverged tone: 40 dB more SNR gives 40.00 +- 0.05 dB less residual (same normalised draws).
    * reference rows: at 40 dB the m1 terms of the weight update that loop_db neglects are 1e-4 of
      the rest, so simulated - loop lies in the same 99.9 % interval (measured -0.16 dB); at 0 dB they
      are first order and add power: simulated > loop (measured +18.8 dB), yet never worse than the
      coherence limit eq21 + 1.5 dB (measured +0.22 dB).
    Switching the noise off fails every two-sided check (the residual drops by > 50 dB)."""
    from scipy.stats import gamma

    from avc.studies.fxlms import noise_sweep

    K = 24
    lo, hi = 10 * np.log10(gamma.ppf([0.0005, 0.9995], K, scale=1.0 / K))
    js = noise_sweep(scn, "c3", 300.0, snrs_db=(0.0, 40.0), duration_s=0.8, seed=1, seeds=K)
    rows = {(r["noise"], r["snr_db"]): r for r in js["rows"]}
    assert len(rows) == 4 and not any(r["diverged"] for r in rows.values())
    for snr in (0.0, 40.0):
        r = rows["sensor", snr]
        assert lo < r["difference_db"] < hi, r
        realised_offset = r["realised_noise_db"] - r["eq21_db"]
        assert abs(r["difference_db"] - realised_offset) < 0.5, r
        assert lo < realised_offset < hi
    assert abs(rows["sensor", 0.0]["residual_db"] - rows["sensor", 40.0]["residual_db"] - 40.0) < 0.05
    r40, r0 = rows["reference", 40.0], rows["reference", 0.0]
    assert lo < r40["difference_db"] < hi, r40
    assert r0["loop_db"] < r0["residual_db"] < r0["eq21_db"] + 1.5, r0


def test_sensor_noise_floor_averaged_over_seeds(scn):
    """Mean line power of the physical residual over 6 seeds = the expected DFT-bin power of the
    sensor noise, 4 sigma^2/N_w, within 2 dB (one realisation is exponential-distributed)."""
    from avc.studies.fxlms import fxlms_case
    from avc.engine.metrics import line_amplitudes
    from avc.engine.metrics import tail_window as _tail_window

    p, pred = [], []
    for seed in range(6):
        js, r = fxlms_case(scn, "c3", 300.0, duration_s=0.6, snr_err_db=20.0, seed=seed, keep_result=True)
        nw = _tail_window(len(r.tail_e), r.fs_hz, 300.0)
        p.append(abs(line_amplitudes(r.tail_e[-nw:, 0], r.tail_phase_rad[-nw:], [1])[0]) ** 2)
        pred.append(4 * r.rms_uncontrolled_m_s2 ** 2 / 100.0 / nw)
    assert abs(10 * np.log10(np.mean(p) / np.mean(pred))) < 2.0


# ---------------------------------------------------------------- saturation and run-up on the rotor

def test_force_limit_below_the_required_force_saturates_without_nan(scn):
    """c4, 300 Hz needs 0.775 N; with a 0.4 N limit the run saturates (verdict names the force limit),
    stays finite, |F(t)| <= 0.4 N, and the steady line amplitude is at most that of a square wave of
    the limit, 4/pi x 0.4 N (the clipped fundamental can exceed the limit itself)."""
    from avc.studies.fxlms import fxlms_case

    js0 = fxlms_case(scn, "c4", 300.0, duration_s=0.6)
    assert js0["force_n"][0] > 0.6 and not js0["saturated"]
    js, r = fxlms_case(scn, "c4", 300.0, duration_s=0.6, force_limit_n=0.4, keep_result=True)
    assert js["saturated"] and js["saturation"] == ["force"] and "force limit" in js["verdict"]
    assert not js["diverged"] and not js["within_limits"]
    assert np.all(np.isfinite(r.tail_e)) and np.all(np.isfinite(r.tail_f))
    assert np.max(np.abs(r.f_dec)) <= 0.4 + 1e-12 and np.max(np.abs(r.tail_f)) <= 0.4 + 1e-12
    assert js["force_n"][0] <= 4 / np.pi * 0.4 * (1 + 1e-6)
    assert js["attenuation_db"][0] < js0["attenuation_db"][0]


def test_voltage_limit_keeps_the_stack_voltage_in_its_window(scn):
    """c4, 300 Hz needs 382 V of dynamic stack voltage; with --voltage-limit 100 V the per-sample
    clamp keeps V(t) = (F + K_p x_r)/(K_p d33) within +-100 V over the whole recorded run. The 382 V
    (x_r the total actuator displacement, TE part included) is a regression pin of THIS corrected
    rotor model within 1 % (the old model gave ~394 V; the band 380-410 V passed both); regenerate
    with `python -m avc fxlms --concept c4 --mesh-hz 300 --duration-s 0.6 --voltage-limit 500 --json`."""
    from avc.studies.fxlms import fxlms_case

    js, r = fxlms_case(scn, "c4", 300.0, duration_s=0.6, voltage_limit_v=100.0, keep_result=True)
    assert js["saturation"] == ["voltage"] and "voltage window" in js["verdict"] and not js["diverged"]
    kp, d33 = scn.piezo.stiffness_n_per_m, scn.piezo.d33_m_per_v
    for f, x in ((r.tail_f, r.tail_x), (r.f_dec, r.x_dec)):
        v = (f + kp * x) / (kp * d33)
        assert np.all(np.isfinite(v)) and np.max(np.abs(v)) <= 100.0 * (1 + 1e-9)
        assert np.max(np.abs(v)) > 99.0   # the clamp is what holds it, not a small demand
    js500 = fxlms_case(scn, "c4", 300.0, duration_s=0.6, voltage_limit_v=500.0)
    assert not js500["saturated"] and js500["voltage_v"][0] == pytest.approx(382.0, rel=0.01)
    with pytest.raises(InputError, match="^voltage_limit_v applies to the stack concepts"):
        fxlms_case(scn, "c1_force", 300.0, duration_s=0.1, voltage_limit_v=100.0)


def test_runup_model_tracking_the_instantaneous_frequency(scn):
    """c4, 250 -> 350 Hz in 2 s at the default mu: with the model tracking the instantaneous mesh
    frequency the line attenuation at the end is > 35 dB (measured 40.8 dB); with the final
    frequency's gain throughout the model's phase error passes 90 deg on the ramp and the loop
    diverges (no default mu exists; run at the tracking run's mu without the check)."""
    from avc.studies.fxlms import fxlms_case

    js = fxlms_case(scn, "c4", 250.0, mesh_hz_end=350.0, duration_s=2.0)
    assert js["model_tracking"] == "instantaneous" and js["mesh_hz_end"] == 350.0 and not js["diverged"]
    assert js["attenuation_db"][0] > 35.0
    with pytest.raises(StabilityError):
        fxlms_case(scn, "c4", 250.0, mesh_hz_end=350.0, duration_s=2.0, track_model=False)
    jf = fxlms_case(scn, "c4", 250.0, mesh_hz_end=350.0, duration_s=2.0, track_model=False, mu=js["mu"],
                    check_stability=False)
    assert jf["model_tracking"] == "final" and (jf["diverged"] or jf["attenuation_db"][0] < 0.0)
    # a diverged run reports no residual (None), a finished one a finite level
    assert all((x is None) if jf["diverged"] else math.isfinite(x) for x in jf["residual_db"])


def test_sensor_noise_line_residual_pinned_to_the_closed_loop_closed_form(scn):
    """c4, 300 Hz, SNR_e = 20 dB: the physical line residual power, averaged over 20 seeds, equals the
    converged loop's closed form E|X|^2 = sigma^2 (4/N^2)[N R(0) + 2 sum (N-m) R(m) cos(w m)]
    (line_noise_power: the eigen closed form of the LTI notch loop) within 2 dB (the mean of 20
    exponential variables has a 1-sigma spread of 0.9 dB; measured 0.1 dB with 24 seeds). The closed
    form sits below the white DFT-bin floor 4 sigma^2/N_w by the notch's finite bandwidth (0.5 dB
    for this 0.12 s tail), and a 180 deg model error flips the sign of the loop, so the closed form
    refuses it."""
    from avc.engine.arrays import loop_arrays
    from avc.engine.metrics import line_amplitudes, tail_window
    from avc.engine.noise import line_noise_power
    from avc.engine.paths import secondary_path
    from avc.engine.rotor import rotor_loop
    from avc.studies.fxlms import fxlms_case

    dur, fm = 0.6, 300.0
    p = []
    for seed in range(20):
        js, r = fxlms_case(scn, "c4", fm, duration_s=dur, snr_err_db=20.0, seed=seed, keep_result=True)
        nw = tail_window(len(r.tail_e), r.fs_hz, fm)
        p.append(abs(line_amplitudes(r.tail_e[-nw:, 0], r.tail_phase_rad[-nw:], [1])[0]) ** 2)
    rl = rotor_loop(scn, "c4", fm, dur)
    lp = loop_arrays(rl.plant, rl.displacement_outputs)
    om = np.array([2 * np.pi * fm / rl.plant.fs_hz])
    s = secondary_path(rl.plant, [fm], 1)[:, 0, 0]
    sigma2 = r.rms_uncontrolled_m_s2 ** 2 / 100.0
    pred = sigma2 * line_noise_power(lp, om, s, r.mu, 1, nw, "sensor")
    assert abs(10 * np.log10(np.mean(p) / pred)) < 2.0
    floor = 4 * sigma2 / nw
    assert -3.0 < 10 * np.log10(pred / floor) < 0.0
    with pytest.raises(StabilityError):
        line_noise_power(lp, om, -s, r.mu, 1, nw, "sensor")
