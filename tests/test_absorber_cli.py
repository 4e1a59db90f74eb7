"""``avc absorber`` as the command line runs it (conftest.run_cli): JSON keys and values against
plant.absorber, bad input -> exit 2 with exactly one stderr line, outputs written with --out."""
import json
import math

import numpy as np
import pytest

from conftest import run_cli
from avc.reference import rhs_paper_reference
from plant import absorber as A


def run(*args):
    return run_cli("absorber", *args)


def test_params_json_keys_and_values():
    r = run("params", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    for k in ("omega1_rad_s", "k_n_per_m", "c_n_s_per_m", "mbar", "mu", "kappa", "v", "model"):
        assert k in js
    p = A.AbsorberParams()
    assert js["model"] == "eq2"
    assert js["omega1_rad_s"] == pytest.approx(A.omega1_rad_s(p), rel=1e-12)
    assert js["k_n_per_m"] == pytest.approx(p.m_kg * A.omega1_rad_s(p) ** 2, rel=1e-12)
    assert js["c_n_s_per_m"] == pytest.approx(2 * p.m_kg * math.sqrt(p.k_n_per_m / p.m_kg) * 0.007, rel=1e-12)
    assert js["kappa"] == pytest.approx(0.1194, rel=5e-4)
    rp = json.loads(run("params", "--json", "--model", "paper").stdout)
    assert rp["kappa"] == pytest.approx(0.2188, rel=5e-4)


def test_params_set_override_changes_result():
    r = run("params", "--json", "--set", "gear.k0_n_per_m=6.67e7")
    js = json.loads(r.stdout)
    assert js["omega1_rad_s"] == pytest.approx(3.3472e4, rel=2e-5)


def test_params_human_table():
    """The table's numbers are the model's: omega1 and k = m omega1^2 against plant.absorber, to the
    6 significant digits printed (half a unit of the last printed digit)."""
    r = run("params")
    assert r.returncode == 0, r.stderr
    rows = {line.split("  ")[1].strip(): line.split() for line in r.stdout.splitlines()[2:] if line.strip()}
    p = A.AbsorberParams()
    w1 = A.omega1_rad_s(p)
    assert float(rows["omega1 [rad/s]"][-2]) == pytest.approx(w1, abs=0.05)
    assert float(rows["omega1 [rad/s]"][-1]) == 34026.0                      # the paper's value beside it
    assert float(rows["k = m omega1^2 [N/m]"][-2]) == pytest.approx(p.m_kg * w1 ** 2, rel=5e-6)


def test_slowflow_json_and_out(tmp_path):
    r = run("slowflow", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert len(js["sigma"]) == 16 and js["sigma"][0] == -0.4 and js["sigma"][-1] == 0.35
    assert js["model"] == "paper"
    p = A.AbsorberParams()
    closed = A.delta_a1_closed(p, js["sigma"]) * 1e5
    assert max(abs(a - b) for a, b in zip(js["delta_a1"], closed)) < 1e-3
    assert js["bandwidth"]["half_max"]["sigma2"] == pytest.approx(0.25268, abs=1e-4)
    assert js["bandwidth"]["max_over_sqrt2"]["sigma2"] == pytest.approx(0.13407, abs=1e-4)
    assert js["paper_table3"][0] == 3.254
    for f in ("fig3_exchange.png", "fig6_damping.png", "fig6_decay_rate.png", "fig7_sigma.png",
              "fig8_bandwidth.png", "slowflow.json"):
        assert (tmp_path / f).stat().st_size > 1000
    assert "NaN" not in r.stdout


def test_simulate_json_keys_and_consistency(tmp_path):
    r = run("simulate", "--case", "transient", "--t-end", "0.02", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    for k in ("amplitude_without_um", "amplitude_with_um", "paper_without_um", "paper_with_um", "model",
              "assumptions"):
        assert k in js
    assert js["model"] == "eq2" and js["assumptions"]
    assert "NaN" not in r.stdout
    # the locked run with the 20.5 um kick decays at the mesh damping rate cm/(2 me) (1.7 /s)
    p = A.AbsorberParams().with_(k0_n_per_m=6.67e7)
    start = js["rows"][0]["initial_without_um"]
    assert start == pytest.approx(20.5 + 0.0, rel=2e-3)
    decay = math.exp(-p.cm_n_s_per_m / (2 * p.me_kg) * (0.02 - 0.005))
    assert js["amplitude_without_um"] == pytest.approx(start * decay, rel=5e-3)
    assert (tmp_path / "absorber_transient.npz").stat().st_size > 1000
    assert (tmp_path / "absorber_transient_0.png").stat().st_size > 1000
    assert r.stderr == ""


def test_simulate_paper_model_fig5_short():
    """The CLI's fig5 amplitudes (numba RK4, 128 steps a period, extrema at step resolution) against an
    independent integration of the same equations: scipy DOP853 (rtol 1e-11) of the plain-Python RHS
    of Eqs. (12)-(13), delta sampled at 256 points a period of the highest frequency over the same
    window (0.01, 0.03] s. Tolerance 3e-4 relative: sampling the extrema at the RK4 steps can miss a
    peak by up to 1 - cos(pi/128) = 3.0e-4 (RK4's own error at this step is ~1e-8). Measured 6.7e-5
    (with, 284.902 um) and 1.7e-5 (without, 286.121 um). The absorber already takes 1.2 um off."""
    from scipy.integrate import solve_ivp

    from avc.studies.absorber import _runs
    from avc.scenario import load_absorber_scenario

    r = run("simulate", "--case", "fig5", "--model", "paper", "--t-end", "0.03", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert js["model"] == "paper" and js["paper_without_um"] is None
    assert js["t_eval_s"] == 0.03 and js["window_s"] == 0.02
    group = js["primary"].rsplit(", with", 1)[0]
    runs = [x for x in _runs(load_absorber_scenario(), "fig5", "paper") if x["group"] == group]
    assert len(runs) == 2
    t_end, window = 0.03, 0.02
    for x in runs:
        p = x["params"]
        pv = A.param_vector(p, model="paper", locked=x["locked"])
        sol = solve_ivp(rhs_paper_reference, (0.0, t_end), x["y0"], method="DOP853", rtol=1e-11,
                        atol=1e-16, args=(pv,), dense_output=True)
        w_max = A.step_size(p, 128, "paper")[1]
        tt = np.linspace(t_end - window, t_end, int(window * w_max / (2 * math.pi) * 256) + 1)
        delta = -(p.rg_m / p.mbar) * sol.sol(tt)[0]
        ref_um = 0.5e6 * (delta.max() - delta.min())
        key = "amplitude_without_um" if x["locked"] else "amplitude_with_um"
        assert js[key] == pytest.approx(ref_um, rel=3e-4), (key, js[key], ref_um)
    assert js["amplitude_with_um"] < js["amplitude_without_um"] - 0.5


@pytest.mark.parametrize("args", [
    ("simulate", "--case", "nope"),
    ("simulate", "--case", "fig5", "--model", "bogus"),
    ("params", "--set", "absorber.m_kg=-1"),
    ("params", "--set", "absorber.m_kg=nan"),
    ("params", "--set", "absorber.bogus=1"),
    ("params", "--set", "nosuch.key=1"),
    ("slowflow", "--sigma-step", "0"),
    ("slowflow", "--sigma-step", "-0.1"),
    ("slowflow", "--sigma-min", "0.3", "--sigma-max", "-0.3"),
    ("slowflow", "--sigma-min", "nan"),
    ("simulate", "--case", "te", "--t-end", "-1"),
    ("params", "--scenario", "/nonexistent/absorber.toml"),
])
def test_bad_input_exit_2_one_line(args):
    r = run(*args)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr


def test_unknown_key_in_file_named(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[absorber]\nmass_kg = 0.02\n")
    r = run("params", "--scenario", str(f))
    assert r.returncode == 2 and "absorber.mass_kg" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_simulate_table_one_unit_and_precision_per_column():
    """The transient table: amplitudes in um with two decimals in every column (the paper's too), '-'
    where there is no number, each reading printed once and whole above its runs, stiffness in N/m;
    every number is the JSON's, rounded."""
    import re

    text = run("simulate", "--case", "transient", "--t-end", "0.31").stdout
    js = json.loads(run("simulate", "--case", "transient", "--t-end", "0.31", "--json").stdout)
    lines = text.splitlines()
    assert any("without [um]" in ln and "paper w [um]" in ln for ln in lines)
    groups = [r["group"] for r in js["rows"]]
    for g in dict.fromkeys(groups):
        assert sum(ln.strip() == g for ln in lines) == 1 and "N/m" in g and "N/mm" not in g
    rows = [ln for ln in lines if re.match(r"^\s+(with c = \S+\s+)?(start|\d)", ln)]
    cells = [c for ln in rows for c in ln.split()[-4:]]
    assert cells and all(c == "-" or re.fullmatch(r"\d+\.\d\d", c) for c in cells), cells
    first = next(ln for ln in rows if "start" in ln).split()[-4:]
    r0 = js["rows"][0]
    assert first[:3] == [f"{r0['initial_without_um']:.2f}", f"{r0['initial_with_um']:.2f}",
                         f"{r0['paper_initial_um']:.2f}"]
