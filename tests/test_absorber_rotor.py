"""The absorber on the FE rotor: locked = plain rotor, energy conservation, kernel vs reference, step refinement."""
import numpy as np
import pytest

from avc.studies.absorber_rotor import tone_amplitude
from avc.studies.frequency import RotorFRF, concept_study
from avc.reference import rotor_absorber_rk4_reference
from plant.absorber_rotor import add_point_mass_on_gear, build_rotor_absorber, energy, simulate
from plant.modal import modal_solution
from plant.rotor import RotorParams, build_rotor


@pytest.fixture(scope="module")
def ra_mesh():
    return build_rotor_absorber(RotorParams(), 0.02, 0.03, 0.007, "mesh")


@pytest.fixture(scope="module")
def ra_torsion():
    return build_rotor_absorber(RotorParams(), 0.02, 0.03, 0.007, "torsion")


def test_tuning_and_targets(ra_mesh, ra_torsion):
    """The 20 g at 30 mm lowers the bare rotor's mesh (6927.0 Hz) and gear-pair torsion (192.30 Hz)
    modes (added mass cannot raise an eigenfrequency: Rayleigh); pinned within 1e-4 to THIS corrected
    model's values, regression pins (regenerate: plant.absorber_rotor.build_rotor_absorber(RotorParams(),
    0.02, 0.03, 0.007, target).target_f_hz): 6853.75 Hz and 189.763 Hz."""
    assert ra_mesh.target_label.startswith("mesh")
    assert ra_torsion.target_label.startswith("torsion, gear pair")
    assert ra_mesh.target_f_hz == pytest.approx(6853.75, rel=1e-4) and ra_mesh.target_f_hz < 6927.0
    assert ra_torsion.target_f_hz == pytest.approx(189.763, rel=1e-4) and ra_torsion.target_f_hz < 192.30
    for ra in (ra_mesh, ra_torsion):
        wt = 2 * np.pi * ra.target_f_hz
        assert np.sqrt(ra.k_n_per_m / ra.mass_kg) == pytest.approx(wt, rel=1e-12)
        assert ra.c_n_s_per_m / (2 * ra.mass_kg * wt) == pytest.approx(0.007, rel=1e-12)


def test_locked_absorber_equals_the_plain_rotor_with_its_mass(ra_torsion):
    """Locked, from the linear steady state: the housing tone equals the FRF of the rotor + point mass."""
    f = 300.0
    run = simulate(ra_torsion, 0.02, f, 27, (10e-6,), (0.0,), locked=True)
    a = tone_amplitude(run.t_s, run.housing_accel_m_s2, f)
    model = add_point_mass_on_gear(build_rotor(RotorParams()), 0.02, 0.03)
    ms = modal_solution(model.M, model.K, 0.05)
    pl = RotorFRF(model, ms)
    w = 2 * np.pi * np.array([f])
    expected_all = abs(w[0] ** 2 * pl.frf(w, pl.unit("housing"), model.te_force)[0]) * 10e-6
    # kept modes only (what the time integration carries) -- RK4 at 0.25/w_max: better than 1e-6
    g = pl.modal_den(w)[:, ra_torsion.keep]
    phi = ms.phi[:, ra_torsion.keep]
    kept = abs(w[0] ** 2 * (g @ ((pl.unit("housing") @ phi) * (model.te_force @ phi)))[0]) * 10e-6
    assert a == pytest.approx(kept, rel=1e-6)
    # truncation at 25 kHz changes the housing acceleration at 300 Hz by < 0.1 %
    assert kept == pytest.approx(expected_all, rel=1e-3)


def test_the_steady_step_keeps_the_lines(ra_torsion):
    """The steady runs' RK4 step (w_max h <= 0.8: 5 us here, against 1.67 us at simulate's 0.25 / w_max):
    locked, the housing line is still the closed form of the kept modes within 1e-6 (measured 3.5e-10), and
    the free absorber's line at its tuning point moves by less than 1e-5 dB when the step is halved
    (measured 1.5e-7 dB)."""
    from avc.studies.absorber_rotor import OUTPUT_FS_HZ, steady_step_s
    from plant.absorber_rotor import locked_line_amplitude

    w_max = float(ra_torsion.modes.omega_rad_s[ra_torsion.keep].max())
    h = steady_step_s(w_max, 300.0, 1)
    assert h == pytest.approx(5e-6, rel=1e-12) and w_max * h <= 0.8
    assert round(1.0 / (OUTPUT_FS_HZ * h)) == 1.0 / (OUTPUT_FS_HZ * h)    # whole steps per saved sample
    run = simulate(ra_torsion, 0.02, 300.0, 27, (10e-6,), (0.0,), locked=True, h_s=h)
    closed = locked_line_amplitude(ra_torsion, 2 * np.pi * 300.0, (10e-6,), (0.0,))
    assert tone_amplitude(run.t_s, run.housing_accel_m_s2, 300.0) == pytest.approx(closed, rel=1e-6)
    f = ra_torsion.target_f_hz
    lines = []
    for step in (h, h / 2):
        run = simulate(ra_torsion, 0.1, f, 27, (10e-6,), (0.0,), h_s=step)
        lines.append(20 * np.log10(tone_amplitude(run.t_s[-400:], run.housing_accel_m_s2[-400:], f)))
    assert abs(lines[0] - lines[1]) < 1e-5


def test_zero_mass_absorber_is_the_baseline_rotor(baseline):
    ra = build_rotor_absorber(RotorParams(), 0.0, 0.03, 0.007, "mesh")
    f = 500.0
    run = simulate(ra, 0.02, f, 27)
    a = tone_amplitude(run.t_s, run.housing_accel_m_s2, f)
    st = concept_study(baseline, f, f + 1, 2, concepts=("c3",))
    assert a == pytest.approx(abs(st.housing_accel_te["baseline"][0]), rel=1e-3)


@pytest.mark.parametrize("target", ["mesh", "torsion"])
def test_energy_conserved_free_and_undamped(target, ra_mesh, ra_torsion):
    ra = ra_mesh if target == "mesh" else ra_torsion
    n = len(ra.keep)
    rng = np.random.default_rng(3)
    q0 = 1e-7 * rng.standard_normal(n)
    qd0 = 1e-4 * rng.standard_normal(n)
    spin = np.flatnonzero(ra.modes.omega_rad_s[ra.keep] == 0)[0]
    qd0[spin] = 200.0 / ra.phi_g[spin]       # gear spinning at 200 rad/s
    x0, xd0 = 2e-4, 0.05
    from plant import _absorber_rotor_kernels as kern
    w = ra.modes.omega_rad_s[ra.keep]
    E0 = energy(ra, q0, qd0, x0, xd0)
    E_vib = E0 - 0.5 * qd0[spin] ** 2
    drift = []
    for h in (0.25 / w.max(), 0.125 / w.max()):
        steps = int(round(1e-3 / h))
        out = kern.rk4_rotor_absorber(q0, qd0, x0, xd0, w ** 2, np.zeros(n), ra.b_te, ra.phi_g, ra.phi_h,
                                      np.array([0.0]), np.array([0.0]), 0.0, 0, ra.mass_kg, ra.radius_m,
                                      ra.k_n_per_m, 0.0, False, h, steps, steps)
        drift.append(abs(energy(ra, out.q, out.qd, out.x, out.xd) - E0) / E_vib)
    # RK4 is not symplectic: its energy error over a fixed span falls at least as h^4; measured against
    # the vibratory part of the energy (the spin carries ~1e6 times more)
    assert drift[1] < 1e-5 and drift[0] / drift[1] > 12, drift
    # the absorber really exchanged energy with the rotor in that time (the check is not vacuous)
    assert abs(out.x - x0) > 1e-6


def test_kernel_equals_plain_python_reference(ra_torsion):
    ra = ra_torsion
    n = len(ra.keep)
    rng = np.random.default_rng(11)
    q0, qd0 = 1e-7 * rng.standard_normal(n), 1e-3 * rng.standard_normal(n)
    amps, ph = np.array([10e-6, 2e-6]), np.array([0.3, -1.0])
    h, steps, wm = 2e-6, 150, 2 * np.pi * 300
    from plant import _absorber_rotor_kernels as kern
    w = ra.modes.omega_rad_s[ra.keep]
    z = ra.modes.zeta[ra.keep]
    out = kern.rk4_rotor_absorber(q0, qd0, 1e-4, 0.02, w ** 2, 2 * z * w, ra.b_te, ra.phi_g, ra.phi_h, amps, ph,
                                  wm, 0, ra.mass_kg, ra.radius_m, ra.k_n_per_m, ra.c_n_s_per_m, False, h, steps,
                                  steps)
    ref = rotor_absorber_rk4_reference(ra, q0, qd0, 1e-4, 0.02, h, steps, amps, ph, wm)
    for a, b in zip((out.q, out.qd, out.x, out.xd), ref):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.max(np.abs(b)))


def test_time_step_refinement_is_fourth_order(ra_torsion):
    """Halving h divides the error of RK4 by ~16 (TE step from rest: a real transient, absorber free)."""
    ra = ra_torsion
    base = 0.25 / ra.modes.omega_rad_s[ra.keep].max()
    finals = []
    for k in (0.5, 1, 2, 8):
        run = simulate(ra, 2000 * base, 300.0, 27, kind="step", start="rest", h_s=base / k,
                       output_fs_hz=1.0 / (2000 * base))
        fin = run.final_state
        finals.append(np.concatenate([fin.q, fin.qd * 1e-4, [fin.x]]))
    e = [np.linalg.norm(finals[i] - finals[-1]) for i in range(3)]
    # 2h -> h -> h/2 against h/8: 16 x (1 - 1/4096)/(1 - 1/256) ~ 16 for a 4th-order method
    assert 13 < e[0] / e[1] < 20 and 13 < e[1] / e[2] < 20, e


def test_cli_absorber_rotor(cli, tmp_path):
    import json

    r = cli("absorber", "rotor", "--json", "--target-mode", "mesh", "--mesh-hz", "300,800", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert [p["mesh_hz"] for p in js["points"]] == [300.0, 800.0]
    assert js["force_n"] == 0.0 and js["power_va"] == 0.0 and "passive" in js["note"]
    assert js["target_f_hz"] == pytest.approx(6853.75, rel=1e-4)     # see test_tuning_and_targets
    # tuned far above the mesh frequencies, the absorber's dynamics cannot change the steady line (< 0.01 dB)
    assert all(abs(p["attenuation_vs_locked_db"]) < 0.01 for p in js["points"])
    for p in js["points"]:
        assert p["attenuation_vs_no_mass_db"] == pytest.approx(p["housing_no_mass_db"] - p["housing_with_db"],
                                                               abs=1e-12)
    assert json.loads((tmp_path / "absorber_rotor.json").read_text()) == js
    for bad in (("--target-mode", "bogus"), ("--mesh-hz", "0"), ("--set", "absorber_on_rotor.mass_kg=-1")):
        b = cli("absorber", "rotor", *bad)
        assert b.returncode == 2 and len(b.stderr.strip().splitlines()) == 1, b.stderr


def test_locked_line_closed_form_equals_the_locked_simulation():
    """The locked absorber's steady housing line (the closed form the study uses) equals a locked RK4
    run started from that steady state (least-squares tone fit of its last 50 ms) to 1e-6 relative, at
    forced lines and on the torsion tuning; and the tone fit is exact on a synthetic tone whose record is
    not a whole number of periods (where a single-bin DFT leaks)."""
    import numpy as np

    from avc.scenario import load_scenario
    from avc.studies.absorber_rotor import _builder, tone_amplitude
    from plant.absorber_rotor import locked_line_amplitude, simulate

    t = np.arange(933) / 20e3
    assert tone_amplitude(t, 0.7 * np.cos(2 * np.pi * 300.0 * t + 0.3) + 0.1, 300.0) == pytest.approx(0.7, rel=1e-12)
    scn = load_scenario()
    ra = _builder(scn, "torsion")
    amps, ph = scn.time.te_harmonics_m, np.deg2rad(scn.time.te_phases_deg)
    for f in (150.0, 300.0, ra.target_f_hz, 800.0):
        run = simulate(ra, 0.2, f, scn.time.gear_teeth, amps, ph, kind="harmonic", locked=True)
        tail = run.t_s >= run.t_s[-1] - 0.05
        a = tone_amplitude(run.t_s[tail], run.housing_accel_m_s2[tail], f)
        assert locked_line_amplitude(ra, 2 * np.pi * f, amps, ph) == pytest.approx(a, rel=1e-6), f


@pytest.mark.parametrize("kind,locked", [(0, False), (1, False), (0, True)])
def test_kernel_records_equal_the_plain_python_reference(ra_torsion, kind, locked):
    """Every saved sample of the kernel (time, housing displacement and acceleration, absorber x, gear
    rate, absorber torque) against the plain-Python reference: its state after that many steps, and
    the derivative there (the kernel reuses a step's first stage for the sample it saves), to 1e-12;
    with a harmonic TE and a TE step, absorber free and locked."""
    ra = ra_torsion
    n = len(ra.keep)
    rng = np.random.default_rng(5)
    q0, qd0, x0, xd0 = 1e-7 * rng.standard_normal(n), 1e-3 * rng.standard_normal(n), 1e-4, 0.02
    amps, ph = np.array([10e-6, 2e-6]), np.array([0.3, -1.0])
    h, steps, every, wm = 2e-6, 45, 7, 2 * np.pi * 300
    from plant import _absorber_rotor_kernels as kern
    w, z = ra.modes.omega_rad_s[ra.keep], ra.modes.zeta[ra.keep]
    out = kern.rk4_rotor_absorber(q0, qd0, x0, xd0, w ** 2, 2 * z * w, ra.b_te, ra.phi_g, ra.phi_h, amps, ph, wm,
                                  kind, ra.mass_kg, ra.radius_m, ra.k_n_per_m, ra.c_n_s_per_m, locked, h, steps, every)
    ts, yh, ah, xs = out.t_s, out.housing_m, out.housing_accel_m_s2, out.x_m
    ws, tas = out.gear_rate_rad_s, out.torque_nm
    assert len(ts) == steps // every + 1
    m, r, k, pg = ra.mass_kg, ra.radius_m, ra.k_n_per_m, ra.phi_g
    for j, s in enumerate(range(0, steps + 1, every)):
        q, qd, x, xd = rotor_absorber_rk4_reference(ra, q0, qd0, x0, xd0, h, s, amps, ph, wm, kind=kind,
                                                    locked=locked)
        t = s * h
        e = amps[0] if kind == 1 else sum(a * np.cos((i + 1) * wm * t + p) for i, (a, p) in enumerate(zip(amps, ph)))
        qdd = -w ** 2 * q - 2 * z * w * qd + ra.b_te * e
        thd = pg @ qd
        ta = 0.0
        if not locked:
            a = m * x * x + 2 * m * r * x
            ta = -(a * (pg @ qdd) + 2 * m * (r + x) * xd * thd) / (1 + a * (pg @ pg))
        acc = ra.phi_h @ (qdd + pg * ta)
        assert ts[j] == pytest.approx(t, rel=1e-15, abs=1e-300)
        for got, want in ((yh[j], ra.phi_h @ q), (ah[j], acc), (xs[j], x), (ws[j], thd), (tas[j], ta)):
            assert got == pytest.approx(want, rel=1e-12, abs=1e-12 * max(abs(want), 1e-300)), (j, got, want)
    if locked:
        assert np.all(xs == x0) and np.all(tas == 0.0)
    else:
        assert np.ptp(xs) > 0 and np.max(np.abs(tas)) > 0      # the absorber moved and pushed back


def test_both_baselines_named_and_the_default_case_shows_the_absorber(baseline, cli):
    """The rotor without the absorber (no mass) and with its mass locked are two baselines, each named;
    the no-mass line equals the full FE model's frequency response (concept study) within 1e-3 dB (the
    absorber's model drops the modes above 25 kHz). The default case includes the tuning point, where
    the absorber's dynamics change the line by more than 1 dB, unlike the forced lines (< 0.01 dB)."""
    from avc.studies.absorber_rotor import absorber_rotor_study
    from avc.studies.frequency import study_on_grid

    res = absorber_rotor_study(baseline, transient=False)
    assert set(res["baselines"]) == {"no_mass", "locked"}
    pts = res["points"]
    f = [p["mesh_hz"] for p in pts]
    assert res["target_mode"] == "torsion" and round(res["target_f_hz"], 1) in f and len(f) == 5
    fd = study_on_grid(baseline, f)
    for p, acc in zip(pts, fd.housing_accel_te["baseline"]):
        assert p["housing_no_mass_db"] == pytest.approx(20 * np.log10(abs(acc)), abs=1e-3)
    (tuned,) = [p for p in pts if abs(p["mesh_hz"] - res["target_f_hz"]) < 0.1]
    forced = [p for p in pts if p is not tuned]
    assert tuned["absorber_stroke_max_m"] > 10 * max(p["absorber_stroke_max_m"] for p in forced)
    assert abs(tuned["attenuation_vs_locked_db"]) > 10 * max(abs(p["attenuation_vs_locked_db"]) for p in forced)
    r = cli("absorber", "rotor")
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.strip()[:1].isdigit()]
    assert len(lines) == 5
    for ln, p in zip(lines, pts):
        words = ("quieter by" if p["attenuation_vs_no_mass_db"] > 0 else "louder by")
        assert words in ln.split("/")[0], ln
