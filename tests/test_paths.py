"""``avc paths`` and avc.studies.paths: the primary and secondary paths, continuous and sampled
(issue 22, "paths a user can look at")."""
import json

import numpy as np
import pytest
from scipy.linalg import expm

F3 = (150.0, 300.0, 800.0)


@pytest.fixture(scope="module")
def c4_paths(baseline):
    from avc.studies.paths import path_study

    return path_study(baseline, "c4")


def _at(res, f):
    return int(np.argmin(np.abs(res.f_hz - f)))


def test_continuous_receptance_equals_avc_concepts(cli, c4_paths):
    """The continuous secondary path is the receptance avc concepts works with (housing acceleration
    per N): its dB equal concepts' unit_accel_db at three frequencies within 1e-9 dB, through both
    commands' JSON."""
    js_c = json.loads(cli("concepts", "--json", "--concepts", "c4").stdout)
    js_p = json.loads(cli("paths", "--concept", "c4", "--json").stdout)
    for f in F3:
        i, k = js_c["f_hz"].index(f), js_p["f_hz"].index(f)
        assert js_p["secondary"]["c4"]["continuous"]["magnitude_db"][k] == pytest.approx(
            js_c["concepts"]["c4"]["unit_accel_db"][i], abs=1e-9)
    # and the complex values against the concept study's receptance itself, -w^2 h_hr
    from avc.scenario import load_scenario
    from avc.studies.frequency import study_on_grid

    st = study_on_grid(load_scenario(), list(F3), concepts=("c4",))
    w = 2 * np.pi * np.asarray(F3)
    got = np.array([c4_paths.secondary_continuous[_at(c4_paths, f), 0] for f in F3])
    np.testing.assert_allclose(got, -(w ** 2) * st.h_hr["c4"], rtol=1e-9)


def test_sampled_path_is_the_closed_form_zoh_of_the_modal_model(baseline, c4_paths):
    """The sampled path equals the ZOH of the continuous modal model computed independently: per
    modal block the matrix exponential of [[Ac, bc], [0, 0]] T gives (Phi, Gamma), then
    S = z^{-D} (sum_i c_i (zI - Phi_i)^{-1} Gamma_i + d), within 1e-9 relative at three frequencies."""
    import avc

    p = avc.rotor_plant(baseline, "c4")
    T, D = 1.0 / p.fs_hz, baseline.time.delay_samples
    o, u = p.error_outputs[0], p.actuator_inputs[0]
    for f in F3:
        z = np.exp(2j * np.pi * f * T)
        h = p.d[o, u]
        for i in range(p.n_blocks):
            ac = np.array([[p.ac[0][i], p.ac[1][i]], [p.ac[2][i], p.ac[3][i]]])
            aug = np.zeros((3, 3))
            aug[:2, :2], aug[:2, 2] = ac, p.bc[u, :, i]
            e = expm(aug * T)
            x = np.linalg.solve(z * np.eye(2) - e[:2, :2], e[:2, 2])
            h = h + p.c[o, 0, i] * x[0] + p.c[o, 1, i] * x[1]
        s = c4_paths.secondary_sampled[_at(c4_paths, f), 0]
        assert s == pytest.approx(h * z ** -D, rel=1e-9)


def test_impulse_response_is_the_sampled_path_in_time(baseline):
    """A long secondary impulse response (12 time constants of the slowest mode), summed as a
    z-transform, gives the sampled path within 1e-4; it is zero for the delay."""
    from avc.studies.paths import path_study

    res = path_study(baseline, "c4", 290.0, 310.0, 3, n_taps=1 << 15)
    n = np.arange(res.t_s.size)
    h = res.secondary_impulse[:, 0]
    assert np.all(h[:res.delay_samples] == 0.0)
    for k, f in enumerate(res.f_hz):
        s = np.sum(h * np.exp(-2j * np.pi * f / res.fs_hz * n))
        assert s == pytest.approx(res.secondary_sampled[k, 0], rel=1e-4)


def test_cli_writes_json_and_figure_together(cli, tmp_path):
    r = cli("paths", "--concept", "c3+c4", "--points", "91", "--taps", "256", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert sorted(q.name for q in (tmp_path / "o").iterdir()) == ["paths.json", "paths.png"]
    js = json.loads((tmp_path / "o" / "paths.json").read_text())
    assert set(js["secondary"]) == {"c3", "c4"} and len(js["f_hz"]) == 91 and len(js["t_s"]) == 256
    assert "lag [deg]" in r.stdout and len([ln for ln in r.stdout.splitlines() if ln.strip()[:1].isdigit()]) == 10


def test_figure_lines_and_units(baseline):
    from avc.report.paths import paths_figure
    from avc.studies.paths import path_study

    res = path_study(baseline, "c3+c4", points=31, n_taps=128)
    fig = paths_figure(res)
    p_ax, s_ax, ph_ax, ip_ax, is_ax = fig.axes[:5]
    assert len(p_ax.lines) == 1 and len(s_ax.lines) == len(ph_ax.lines) == 4 and len(is_ax.lines) == 2
    np.testing.assert_allclose(s_ax.lines[1].get_ydata(), 20 * np.log10(np.abs(res.secondary_sampled[:, 0])))
    assert "(m/s^2)/m" in p_ax.get_ylabel() and "(m/s^2)/N" in s_ax.get_ylabel() and "[deg]" in ph_ax.get_ylabel()
    assert "[ms]" in is_ax.get_xlabel()


@pytest.mark.parametrize("args, needle", [
    (("--concept", "c9"), "concept"), (("--concept", "c4", "--f-max-hz", "20000"), "f-max-hz"),
    (("--concept", "c4", "--taps", "0"), "taps"), (("--concept", "c4", "--points", "1"), "points"),
])
def test_bad_input(cli, tmp_path, args, needle):
    r = cli("paths", *args, "--out", str(tmp_path / "o"))
    # (the library names its parameter, f_max_hz; the command line its flag, --f-max-hz)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr.replace("_", "-"), \
        r.stderr
    assert not (tmp_path / "o").exists()
