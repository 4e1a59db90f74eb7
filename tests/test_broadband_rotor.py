"""Broadband FIR FxLMS on the rotor (avc.studies.broadband, ``avc fxlms --reference``): a TE with a random
part beside the mesh lines; the TE, its random part, or a neutralised structure sensor as the reference."""
import json

import numpy as np
import pytest
from scipy import signal

import avc
from avc.studies.broadband import broadband_case, random_te


@pytest.fixture(scope="module")
def scn():
    return avc.load_scenario()


def test_random_te_has_its_rms_and_band():
    """The random TE: the stated RMS exactly, and 95 % of its power inside the band (Welch; a 4th-order
    Butterworth run forward and back: measured 97 %)."""
    x = random_te(200_000, 20_000.0, 1e-7, (100.0, 1000.0), seed=3)
    assert abs(np.sqrt(np.mean(x ** 2)) / 1e-7 - 1) < 1e-12
    f, p = signal.welch(x, fs=20_000.0, nperseg=4096)
    inside = np.sum(p[(f >= 100) & (f <= 1000)]) / np.sum(p)
    assert inside > 0.95
    assert not np.array_equal(x, random_te(200_000, 20_000.0, 1e-7, (100.0, 1000.0), seed=4))


def test_the_sensor_reference_is_neutralised_exactly(scn):
    """A reference at dvn4.uz with exact neutralisation is the sensor's response to the TE alone: the full
    convolution with that output's impulse response to the TE input, within 1e-9 of its peak."""
    case = broadband_case(scn, "c1_force", reference="dvn4.uz", duration_s=0.3)
    sp = avc.rotor_plant(scn, "c1_force", sensors=("housing", "dvn4.uz"))
    n = len(case.te_m)
    ir = sp.impulse_response(n, "te", "dvn4.uz_acc")
    want = np.convolve(case.te_m, ir)[:n]
    assert np.max(np.abs(case.reference_samples - want)) <= 1e-9 * np.max(np.abs(want))
    assert case.neutralisation.startswith("exact")


def test_references_on_the_rotor(scn):
    """The TE as the reference: deep attenuation, within 2 dB of the causal Wiener optimum; the look-ahead
    optimum (the causal taps and L/2 more) never below the causal one. The random part alone (40 dB below
    the lines at these settings): its coherence limit and the attenuation stay under 1 dB."""
    te = broadband_case(scn, "c1_force", reference="te", duration_s=1.0, band_hz=(100.0, 400.0)).run.limits
    assert not te.diverged and te.attenuation_db[0] > 30.0
    assert abs(te.attenuation_db[0] - te.wiener_attenuation_db) < 2.0, te.verdict
    assert te.wiener_lookahead_attenuation_db >= te.wiener_attenuation_db - 1e-9
    assert te.band_attenuation_db is not None
    rnd = broadband_case(scn, "c1_force", reference="noise", duration_s=1.0).run.limits
    assert rnd.coherence_limit_db < 1.0 and rnd.attenuation_db[0] < 1.0, rnd.verdict


def test_the_command_line(cli, tmp_path):
    """``avc fxlms --form fir --reference te --band 100,400 --json`` gives the figures; a reference without
    --form fir, or an unknown DOF, is one line on stderr and exit status 2."""
    r = cli("fxlms", "--concept", "c1_force", "--form", "fir", "--reference", "te", "--band", "100,400",
            "--duration-s", "0.5", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert js["reference"] == "te" and js["band_hz"] == [100.0, 400.0]
    assert {"wiener_attenuation_db", "coherence_limit_db", "wiener_lookahead_attenuation_db"} <= set(js)
    r = cli("fxlms", "--concept", "c1_force", "--form", "fir", "--reference", "te", "--duration-s", "0.5",
            "--out", tmp_path / "bb")
    assert r.returncode == 0 and "Wiener optimum" in r.stdout and "cost of causality" in r.stdout
    assert sorted(p.name for p in (tmp_path / "bb").iterdir()) == ["broadband.json", "broadband.png"]
    assert json.loads((tmp_path / "bb" / "broadband.json").read_text())["reference"] == "te"
    for bad in (["--reference", "te"], ["--form", "fir", "--reference", "zz"]):
        r = cli("fxlms", "--concept", "c1_force", "--duration-s", "0.5", *bad)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
