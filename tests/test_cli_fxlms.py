"""`avc fxlms` and `avc noise` as the user runs them (conftest.run_cli): JSON keys, determinism, exit codes."""
import json
import math

import numpy as np
import pytest

from conftest import run_cli

BASE = ["fxlms", "--concept", "c4", "--duration-s", "0.3"]
KEYS = ("concept", "mesh_hz", "fs_hz", "attenuation_db", "residual_db", "uncontrolled_db", "force_n", "voltage_v",
        "current_a", "power_va", "converged_s", "diverged", "within_limits")


def _run(args, timeout=300):
    return run_cli(*args, timeout=timeout)


def _no_nan(obj):
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_no_nan(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_no_nan(v) for v in obj)
    return True


def test_json_keys_and_byte_identical_with_the_same_seed():
    a = _run(BASE + ["--snr-err-db", "30", "--seed", "5", "--json"])
    b = _run(BASE + ["--snr-err-db", "30", "--seed", "5", "--json"])
    assert a.returncode == 0 and b.returncode == 0, a.stderr
    assert a.stdout == b.stdout
    js = json.loads(a.stdout)
    for k in KEYS:
        assert k in js, k
    assert js["concept"] == "c4" and js["voltage_v"][0] > 0 and js["power_va"][0] > 0
    assert js["attenuation_db"][0] > 20.0 and not js["diverged"]
    c = _run(BASE + ["--snr-err-db", "30", "--seed", "6", "--json"])
    assert c.stdout != a.stdout          # the seed does matter
    d = json.loads(_run(["fxlms", "--concept", "c1_force", "--duration-s", "0.3", "--json"]).stdout)
    assert d["voltage_v"] is None and d["current_a"] is None and d["power_va"] is None


def test_mu_above_the_bound_exits_2_naming_the_bound():
    js = json.loads(_run(BASE + ["--json"]).stdout)
    p = _run(BASE + ["--mu", repr(2.0 * js["mu_max"])])
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.count("\n") == 1 and "mu_max" in p.stderr and f"{js['mu_max']:.4g}" in p.stderr


@pytest.mark.parametrize("bad", [["--concept", "c9"], ["--form", "iir"], ["--model", "magic"], ["--mesh-hz", "nan"],
                                 ["--form", "fir", "--taps", "0"], ["--leak", "-0.1"], ["--force-limit-n", "0"],
                                 ["--voltage-limit", "-5"], ["--mesh-hz-end", "20000"]])
def test_bad_input_exits_2_with_one_stderr_line(bad):
    argv = ["fxlms", "--concept", "c4", "--duration-s", "0.05"] + bad
    p = _run(argv)
    assert p.returncode == 2, (bad, p.stderr)
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert p.stdout == ""


def test_diverging_run_reports_diverged_without_nan():
    p = _run(BASE + ["--model-phase-error-deg", "120", "--mu", "3", "--no-stability-check", "--json"])
    assert p.returncode == 0, p.stderr
    js = json.loads(p.stdout)
    assert js["diverged"] is True and "diverged" in js["verdict"] and js["within_limits"] is False
    assert _no_nan(js)
    q = _run(BASE + ["--model-phase-error-deg", "120", "--mu", "3"])   # without the bypass: refused
    assert q.returncode == 2 and q.stderr.count("\n") == 1


def test_out_dir_has_every_file_whole_and_no_staging_left(tmp_path):
    out = tmp_path / "run"
    p = _run(BASE + ["--voltage-limit", "100", "--out", str(out), "--json"])
    assert p.returncode == 0, p.stderr
    names = sorted(f.name for f in out.iterdir())
    assert names == ["fxlms.json", "fxlms.mat", "fxlms.npz", "learning_curve.png", "signals.png", "spectra.png"]
    js = json.loads((out / "fxlms.json").read_text())
    assert js == json.loads(p.stdout) and js["saturation"] == ["voltage"] and js["saturated"]
    import numpy as np

    with np.load(out / "fxlms.npz") as z:
        assert "tail_f" in z and "tail_x" in z
    assert [f.name for f in tmp_path.iterdir()] == ["run"]      # the staging folder is gone
    p2 = _run(BASE + ["--out", str(out)])                        # into an existing folder: files replaced
    assert p2.returncode == 0 and sorted(f.name for f in out.iterdir()) == names
    assert [f.name for f in tmp_path.iterdir()] == ["run"]


def test_out_mat_holds_every_sample_of_the_run(tmp_path):
    """fxlms.mat (scipy.io.loadmat): every array has the run's length N = duration x fs (0.3 s at
    20 kHz: 6000 rows), and it is the run itself, recorded at every sample: at the decimated record's
    instants its measured error and drive equal fxlms.npz's (the same loop, to 1e-12), and over the
    steady tail its physical controlled and uncontrolled error equal the npz's full-rate tail. The
    sensor noise is the difference of measured and physical error, the same with and without
    control; its rms is the one the 40 dB SNR sets (within 5 %, 6000 samples)."""
    from scipy.io import loadmat

    out = tmp_path / "run"
    p = _run(BASE + ["--snr-err-db", "40", "--out", str(out), "--json"])
    assert p.returncode == 0, p.stderr
    js = json.loads(p.stdout)
    m = loadmat(out / "fxlms.mat")
    n = int(round(0.3 * js["fs_hz"]))
    for key in ("t_s", "te_m", "disturbance", "error_uncontrolled", "error_controlled", "error_measured", "drive"):
        assert m[key].shape == (n, 1), key
    assert m["t_s"][1, 0] == pytest.approx(1.0 / js["fs_hz"], rel=1e-12)
    assert [str(x[0]) for x in m["sensors"].ravel()] == ["housing"]
    assert [str(x[0]) for x in m["drive_units"].ravel()] == ["N"]
    with np.load(out / "fxlms.npz") as z:
        idx = np.rint(z["t_dec_s"] * js["fs_hz"]).astype(int)
        idx_ok = idx < n
        np.testing.assert_allclose(m["error_measured"][idx[idx_ok], 0], z["e_dec"][idx_ok, 0], rtol=1e-12, atol=0)
        np.testing.assert_allclose(m["drive"][idx[idx_ok], 0], z["f_dec"][idx_ok, 0], rtol=1e-12, atol=0)
        t0 = int(np.rint(z["tail_t_s"][0] * js["fs_hz"]))
        tail = slice(t0, t0 + len(z["tail_t_s"]))
        np.testing.assert_allclose(m["error_controlled"][tail, 0], z["tail_e"][:, 0], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(m["disturbance"][tail, 0], z["tail_e_uncontrolled"][:, 0], rtol=1e-12, atol=0)
    noise_c = m["error_measured"] - m["error_controlled"]
    noise_u = m["error_uncontrolled"] - m["disturbance"]
    np.testing.assert_allclose(noise_c, noise_u, rtol=1e-9, atol=1e-12 * np.abs(m["disturbance"]).max())
    d_rms = float(np.sqrt(np.mean(m["disturbance"] ** 2)))
    assert float(np.std(noise_c)) == pytest.approx(d_rms * 10 ** (-40 / 20), rel=0.05)


def test_noise_json_rows():
    """c4, 300 Hz, SNR 20 dB, 48 seeds: the simulated line residual equals the loop theory (loop_db)
    within the 99.9 % sampling interval of a mean of 48 exponential DFT-bin powers (-2.3 .. +1.9 dB).
    That spread is all the physics leaves: the sensor row's theory is exact (the loop is LTI in m2),
    and the reference row's neglected m1 terms of the weight update are 1 % (SNR 20 dB) of the rest.
    Measured: reference +0.24 dB, sensor -0.05 dB (it was |diff| < 8 dB with 2 seeds)."""
    from scipy.stats import gamma

    K = 48
    lo, hi = 10 * np.log10(gamma.ppf([0.0005, 0.9995], K, scale=1.0 / K))
    p = _run(["noise", "--concept", "c4", "--duration-s", "0.3", "--snrs-db", "20", "--seeds", str(K), "--json"])
    assert p.returncode == 0, p.stderr
    js = json.loads(p.stdout)
    assert [r["noise"] for r in js["rows"]] == ["reference", "sensor"] and js["seeds"] == K
    for r in js["rows"]:
        assert r["eq21_db"] is not None and r["loop_db"] is not None and r["residual_db"] is not None
        assert r["difference_db"] == pytest.approx(r["residual_db"] - r["loop_db"], abs=1e-9)
        assert lo < r["difference_db"] < hi, r
    assert _run(["noise", "--concept", "c4", "--seeds", "0"]).returncode == 2


def test_truncated_plant_agrees_with_the_full_plant():
    """time.truncate_above_hz: modes above 10 kHz dropped (static correction kept) changes the c4 line
    at 500 Hz by < 0.1 dB uncontrolled and the converged force by < 1 %; fewer modes are stepped."""
    from avc.studies.fxlms import fxlms_case
    from avc.scenario import load_scenario

    full = fxlms_case(load_scenario(), "c4", 500.0, duration_s=0.6)
    cut = fxlms_case(load_scenario(overrides=["time.truncate_above_hz=10000"]), "c4", 500.0, duration_s=0.6)
    assert abs(cut["uncontrolled_db"][0] - full["uncontrolled_db"][0]) < 0.1
    assert cut["force_n"][0] == pytest.approx(full["force_n"][0], rel=0.01)
    assert cut["force_n"][0] != full["force_n"][0]
    assert full["modes_dropped"] == 0 and cut["modes_dropped"] > 0
    assert cut["modes_kept"] + cut["modes_dropped"] == full["modes_kept"] == 75


def test_noise_rows_give_a_confidence_interval_that_holds_the_prediction(baseline):
    """avc noise at its default seeds (8) and duration (2 s): each row's simulated line residual comes
    with the 95 % interval of the seeds' mean power (chi-square, 2 x seeds degrees of freedom), and
    the converged loop's prediction lies inside it for the sensor and the reference noise; the seeds'
    spread is that of the exponential distribution the interval assumes (std / mean within 0.4-1.6)."""
    from scipy.stats import chi2

    from avc.studies.fxlms import line_power_ci_db, noise_sweep

    js = noise_sweep(baseline, "c4", 300.0, (0.0, 20.0, 40.0))
    assert js["seeds"] == 8
    for r in js["rows"]:
        lo, hi = r["residual_ci95_db"]
        assert lo < r["residual_db"] < hi and r["loop_in_ci95"] is True, r
        assert lo <= r["loop_db"] <= hi
        assert 0.4 < r["seed_spread"] < 1.6, r
    # the interval itself against its closed form: 2 S m / chi2 quantiles
    p = [1.0, 2.0, 0.5, 1.5]
    lo, hi = line_power_ci_db(p)
    m = np.mean(p)
    assert lo == pytest.approx(10 * np.log10(8 * m / chi2.ppf(0.975, 8)), abs=1e-12)
    assert hi == pytest.approx(10 * np.log10(8 * m / chi2.ppf(0.025, 8)), abs=1e-12)
    assert line_power_ci_db([1.0]) is None


def test_model_file_a_measured_path_as_the_model(baseline, cli, tmp_path):
    """--model-file: the secondary path measured elsewhere is the model. The sampled path at the line
    (what avc paths gives), written as a .mat frf, drives the narrowband loop exactly as the exact
    model does (the same per-line gain: attenuation and force within 1e-9 relative); its impulse
    response as a .csv drives the FIR form to the same converged force within 1 %; a file of the
    wrong layout is one line, exit 2, naming --model-file."""
    from scipy.io import savemat

    import avc
    from avc.engine.paths import secondary_path

    p = avc.rotor_plant(baseline, "c4")
    s300 = secondary_path(p, [300.0], baseline.time.delay_samples)[0]          # (K, J) at the line
    savemat(tmp_path / "s.mat", {"frf": s300.reshape(1, 1, 1)})
    args = ("fxlms", "--concept", "c4", "--duration-s", "0.6", "--snr-err-db", "inf", "--json")
    exact = json.loads(cli(*args).stdout)
    r = cli(*args, "--model-file", str(tmp_path / "s.mat"))
    assert r.returncode == 0, r.stderr
    meas = json.loads(r.stdout)
    assert meas["model"] == "measured" and exact["model"] == "exact"
    assert meas["attenuation_db"][0] == pytest.approx(exact["attenuation_db"][0], rel=1e-9)
    assert meas["force_n"][0] == pytest.approx(exact["force_n"][0], rel=1e-9)
    h = p.impulse_response(512, p.actuator_inputs[0], p.error_outputs[0], baseline.time.delay_samples)
    np.savetxt(tmp_path / "s.csv", h[:, None], delimiter=",", header="c4 -> housing, (m/s^2)/N per sample")
    fir = ("fxlms", "--concept", "c4", "--form", "fir", "--duration-s", "2", "--snr-err-db", "inf", "--json")
    f_exact = json.loads(cli(*fir).stdout)
    r = cli(*fir, "--model-file", str(tmp_path / "s.csv"))
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["force_n"][0] == pytest.approx(f_exact["force_n"][0], rel=0.01)
    np.savetxt(tmp_path / "two.csv", np.c_[h, h], delimiter=",")
    for bad in (tmp_path / "two.csv", tmp_path / "none.csv", tmp_path / "s.txt"):
        b = cli("fxlms", "--concept", "c4", "--duration-s", "0.2", "--model-file", str(bad))
        assert b.returncode == 2 and len(b.stderr.strip().splitlines()) == 1, b.stderr
        assert b.stderr.startswith("avc fxlms: error: --model-file: "), b.stderr
