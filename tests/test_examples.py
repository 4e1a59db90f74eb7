"""Each script in examples/ runs as a user runs it (a fresh interpreter, exit status 0), and the
numbers it prints are those the library gives for the same call (to the printed digits) or the
closed form it claims (tolerances stated per test)."""
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import cont2discrete

import avc

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
NUM = r"(-?\d+(?:\.\d+)?(?:e[+-]?\d+)?)"


def run_example(name, *args):
    out = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], capture_output=True,
                         text=True, timeout=300, cwd=EXAMPLES.parent)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


def test_python_control_plant_example():
    text = run_example("python_control_plant.py")
    att = float(re.search(r"attenuation at 150 Hz: " + NUM + " dB", text).group(1))
    mu, mu_max = map(float, re.search(r"step size mu: " + NUM + r" \(bound " + NUM + r"\)", text).groups())
    u, u_needed = map(float, re.search(r"command amplitude: " + NUM + r" \(cancellation needs \|P\|/\|S\| = "
                                       + NUM + r"\)", text).groups())
    # |P|/|S| at 150 Hz of the ZOH-sampled plant, from scipy (not python-control, which the example uses)
    fs, f = 20_000.0, 150.0
    w1, w2, z = 2 * np.pi * 200.0, 2 * np.pi * 420.0, 0.05
    a = np.array([[0, 1, 0, 0], [-w1**2, -2 * z * w1, 0, 0], [0, 0, 0, 1], [0, 0, -w2**2, -2 * z * w2]])
    b = np.array([[0, 0], [1.0, 0.5], [0, 0], [1.0, -2.0]])
    ad, bd, cd, _, _ = cont2discrete((a, b, np.array([[1.0, 0, 1, 0]]), np.zeros((1, 2))), 1 / fs, "zoh")
    g = cd @ np.linalg.solve(np.exp(2j * np.pi * f / fs) * np.eye(4) - ad, bd)
    assert u_needed == pytest.approx(abs(g[0, 0]) / abs(g[0, 1]), abs=1e-6)
    assert u == pytest.approx(u_needed, rel=1e-3)           # the converged command is -P/S at the line
    assert att > 40.0
    # the printed step size is the library's default: 0.3 of the computed bound
    assert mu == pytest.approx(0.3 * mu_max, rel=1e-4)


def test_rotor_concepts_example():
    text = run_example("rotor_concepts.py")
    scn = avc.load_scenario()
    study = avc.concept_study(scn)
    assert float(re.search(r"cross-point: " + NUM + " Hz", text).group(1)) == pytest.approx(
        study.crosspoint_hz, abs=0.05)
    rows = {m.group(1): tuple(map(float, m.groups()[1:]))
            for m in re.finditer(r"^(c\w+)\s+" + NUM + r"\s+" + NUM + r"\s+" + NUM + "$", text, re.M)}
    assert sorted(rows) == ["c1_force", "c1_torque", "c2", "c3", "c4"]
    i = int(np.argmin(np.abs(study.f_hz - 300.0)))
    for c, (required, fxlms_n, att_db) in rows.items():
        assert required == pytest.approx(study.force_n(c)[i], abs=5e-5)
        assert fxlms_n == pytest.approx(required, rel=0.02)
    for c in ("c1_torque", "c4"):                 # the loop is deterministic: the same call, the same numbers
        run = avc.fxlms_case(scn, c, mesh_hz=300.0, duration_s=1.0, snr_err_db=40.0)
        assert rows[c][1] == pytest.approx(run["force_n"][0], abs=5e-5)
        assert rows[c][2] == pytest.approx(run["attenuation_db"][0], abs=0.05)


def test_noise_study_example(tmp_path):
    out = tmp_path / "noise"
    text = run_example("noise_study.py", out)
    assert sorted(p.name for p in out.iterdir()) == ["noise.json", "noise.png"]
    assert (out / "noise.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    js = json.loads((out / "noise.json").read_text())
    printed = {int(m.group(1)): tuple(map(float, m.groups()[1:])) for m in re.finditer(
        r"sensor SNR\s+(\d+) dB: residual " + NUM + " dB, Eq. 21 " + NUM + " dB, loop " + NUM + " dB", text)}
    assert sorted(printed) == [0, 20, 40]
    ref = avc.noise_sweep(avc.load_scenario(), "c4", mesh_hz=300.0, snrs_db=(0, 20, 40), duration_s=1.0,
                          seeds=3)
    assert js == json.loads(json.dumps(ref))            # the file is the library's record
    for r in ref["rows"]:
        if r["noise"] == "sensor":
            res, eq21, loop = printed[r["snr_db"]]
            assert (res, eq21, loop) == pytest.approx((r["residual_db"], r["eq21_db"], r["loop_db"]), abs=0.005)
    # sensor noise passes the converged loop linearly: 40 dB more SNR, 40 dB less line residual
    assert printed[0][0] - printed[40][0] == pytest.approx(40.0, abs=0.5)
