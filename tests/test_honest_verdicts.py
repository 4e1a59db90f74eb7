"""Convergence, verdicts and defaults that can be taken at face value (issue 8, part 3).

* converged_s comes from the controlled lines' envelopes, per harmonic (avc.engine.metrics.CONVERGENCE_RULE),
  and is never given for a run held by a limit, with no line attenuation, or diverged;
* a controlled harmonic that carries no disturbance is refused up front;
* ``avc fxlms`` runs at the same 40 dB sensor SNR as ``avc compare``; inf is labelled the numerical floor;
* ``avc compare`` says "noise floor" only within 3 dB of the predicted floor, and shows the absorber on
  the mode it is tuned to.
"""
import json
import math

import numpy as np
import pytest

from avc.engine import metrics as CL
from avc.engine.arrays import loop_arrays
from avc.engine.loop import run_closed_loop
from avc.engine.paths import notch_loop_matrix, secondary_path
from avc.engine.rotor import rotor_loop
from avc.studies.fxlms import fxlms_case
from controllers.fxlms import FxLMSConfig


# ----------------------------------------------------------------------------- converged only when it is

def test_voltage_limited_c4_is_not_converged(baseline):
    """The old learning-curve rule said "converged in 0.0225 s" at -13.9 dB: the stack-voltage window
    holds the line above its uncontrolled level, and the clamp still acts at the end."""
    js = fxlms_case(baseline, "c4", 300.0, duration_s=0.3, voltage_limit_v=100.0, snr_err_db=40.0)
    assert js["attenuation_db"][0] < 0.0                 # measured -13.9 dB at 2 s
    assert js["converged_s"] is None and js["converged_s_per_harmonic"] == [None]
    assert "voltage" in js["saturated_at_end"] and js["verdict"].startswith("not converged")
    assert "converged in" not in js["verdict"]


def test_force_limited_run_with_attenuation_is_held_not_converged(baseline):
    """A clamp can leave real attenuation (14.8 dB here) and a flat envelope: still not "converged",
    since the limit, not the controller, sets the level (the clamp still bites in the final 10 %)."""
    js = fxlms_case(baseline, "c4", 300.0, duration_s=0.3, force_limit_n=0.5, snr_err_db=40.0)
    assert js["attenuation_db"][0] > 5.0
    assert js["saturated_at_end"] == ["force"] and js["converged_s"] is None
    assert "held by the force limit" in js["not_converged_why"][0]
    # the same run without the limit converges: the limit is what refuses it
    free = fxlms_case(baseline, "c4", 300.0, duration_s=0.3, snr_err_db=40.0)
    assert free["converged_s"] is not None and free["saturated_at_end"] == []


def test_no_line_attenuation_is_not_converged(baseline):
    """A step so small the weights do not move: the envelope is flat from t = 0 (the old rule called that
    converged), but the line is not attenuated (|attenuation| < 0.01 dB), so there is nothing converged."""
    js = fxlms_case(baseline, "c4", 300.0, duration_s=0.3, mu=1e-9, snr_err_db=40.0)
    assert abs(js["attenuation_db"][0]) < 0.01
    assert js["converged_s"] is None and js["not_converged_why"][0].startswith("unchanged: the line's level moved by")


def test_line_convergence_rule_on_synthetic_envelopes():
    """The rule itself: a flat envelope is converged only with attenuation > 1 dB; an envelope still
    falling over the final 10 % is not; at the floor, noise excursions below floor + margin are settled."""
    t = np.arange(100) * 0.01
    flat = np.full((1, 100), -40.0)
    thr = np.array([-200.0])
    assert CL.line_convergence(t, flat, thr, [-37.0], [-3.0], 0.0, [])[0] == (
        None, "amplified: the line is louder by 3.0 dB than without control")           # line went up 3 dB
    assert CL.line_convergence(t, flat, thr, [-37.0], [0.5], 0.0, [])[0] == (
        None, "unchanged: the line's level moved by +0.5 dB, within +-1 dB")           # within tolerance
    assert CL.line_convergence(t, flat, thr, [-37.0], [-0.5], 0.0, [])[0][1].startswith("unchanged")
    assert CL.line_convergence(t, flat, thr, [-20.0], [20.0], 0.0, [])[0][0] == pytest.approx(0.0)
    assert CL.line_convergence(t, flat, thr, [-20.0], [20.0], 0.0, ["voltage"])[0][0] is None
    ramp = np.linspace(-20.0, -120.0, 100)[None, :]                                        # 1 dB per window
    c, why = CL.line_convergence(t, ramp, thr, [-20.0], [100.0], 0.0, [])[0]
    assert c is None and "still moving" in why
    # decay to a noise floor at -100 dB (expected), with exponential bin statistics of one draw
    rng = np.random.default_rng(1)
    lv = np.concatenate([np.linspace(-20.0, -100.0, 40), np.full(60, -100.0)])
    noisy = 10 * np.log10(10 ** (lv / 10) * np.where(np.arange(100) >= 40, rng.exponential(1.0, 100), 1.0))
    c, _ = CL.line_convergence(t, noisy[None, :], np.array([-97.0]), [-20.0], [80.0], 0.0, [],
                                settle_db=np.array([-90.0]))[0]
    assert c is not None and 0.3 <= c <= 0.45        # reaches -90 dB (floor + 10) at window 35-40
    c2, _ = CL.line_convergence(t, noisy[None, :], np.array([-200.0]), [-20.0], [80.0], 0.0, [])[0]
    assert c2 is None                                # without the floor, noise never stays within 1 dB


def test_narrowband_converged_s_matches_the_notch_loop_pole(baseline):
    """Clean run (no noise), c4 at 500 Hz, default mu (0.3 x bound): the line envelope decays like
    |z_p|^n with z_p the pole of the exact LTI notch loop nearest e^{j w} (fxlms.md: |1 - a|^n for small
    a). Noise-free, converged_s is the time to fall RESOLUTION_DB = 100 dB below the uncontrolled line:
    predicted 100 / (-20 log10 |z_p| fs) = 0.372 s, measured 0.374 s; tolerance 10 %."""
    f = 500.0
    rl = rotor_loop(baseline, "c4", f, 0.6)
    cfg = FxLMSConfig(form="narrowband")
    r = run_closed_loop(rl.plant, rl.drive, cfg, displacement_outputs=rl.displacement_outputs)
    lp = loop_arrays(rl.plant, rl.displacement_outputs)
    fs = rl.plant.fs_hz
    om = np.array([2 * np.pi * f / fs])
    A = notch_loop_matrix(lp, om, secondary_path(rl.plant, [f], 1)[:, 0, 0], r.mu, 1)
    ev = np.linalg.eigvals(A)
    zp = ev[np.argmin(np.abs(ev - np.exp(1j * om[0])))]
    t_pred = CL.RESOLUTION_DB / (-20 * math.log10(abs(zp)) * fs)
    assert r.residual_floor.startswith("numerical")
    assert r.converged_s_per_harmonic[0] is not None
    assert r.converged_s_per_harmonic[0] == pytest.approx(t_pred, rel=0.10)
    assert r.converged_s == r.converged_s_per_harmonic[0]


def test_diverged_run_has_no_attenuation_number(cli):
    base = ["fxlms", "--concept", "c4", "--duration-s", "0.3", "--model-phase-error-deg", "120", "--mu", "3",
            "--no-stability-check"]
    p = cli(*base, "--json")
    assert p.returncode == 0, p.stderr
    js = json.loads(p.stdout)
    assert js["diverged"] is True and js["diverged_at_s"] > 0
    assert js["attenuation_db"] == [None] and js["residual_db"] == [None] and js["converged_s"] is None
    assert all(math.isfinite(x) for x in js["residual_before_stop_db"])    # kept aside, labelled
    q = cli(*base)
    assert q.returncode == 0 and "diverged at t = " in q.stdout
    assert "(attenuation" not in q.stdout and "no residual or attenuation figure" in q.stdout


# ----------------------------------------------------------------------------- refused up front

@pytest.mark.parametrize("extra, needles", [
    (["--harmonics", "2"], ["harmonic 2", "te_harmonics_m"]),                            # TE has h1 only
    (["--mesh-hz", "6000", "--harmonics", "2", "--set", "time.te_harmonics_m=[10e-6, 2e-6]",
      "--set", "time.te_phases_deg=[0.0, 0.0]"],
     ["harmonic 2", "fs/2"]),                                                          # 12 kHz > 10 kHz
])
def test_a_line_without_disturbance_is_refused(cli, extra, needles):
    p = cli("fxlms", "--concept", "c4", "--duration-s", "0.05", *extra)
    assert p.returncode == 2 and p.stdout == ""
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    for n in needles:
        assert n in p.stderr, p.stderr


def test_refusal_is_in_the_runner_too(baseline):
    from avc.errors import InputError

    rl = rotor_loop(baseline, "c4", 300.0, 0.05)
    with pytest.raises(InputError, match="harmonic 3"):
        run_closed_loop(rl.plant, rl.drive, FxLMSConfig(form="narrowband", harmonics=(1, 3)),
                        displacement_outputs=rl.displacement_outputs)


# ----------------------------------------------------------------------------- defaults and labels

def test_fxlms_default_sensor_snr_is_compare_s(cli):
    from avc.cli.compare import register as reg_cmp
    from avc.cli.fxlms import DEFAULT_SNR_ERR_DB, register as reg_fx
    import argparse

    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    reg_fx(sub)
    reg_cmp(sub)
    fx = ap.parse_args(["fxlms", "--concept", "c4"])
    cp = ap.parse_args(["compare"])
    assert fx.snr_err_db == DEFAULT_SNR_ERR_DB == cp.snr_err_db == 40.0
    p = cli("fxlms", "--concept", "c4", "--duration-s", "0.3", "--json")
    js = json.loads(p.stdout)
    assert js["snr_err_db"] == 40.0 and js["residual_floor"] == "sensor noise"
    assert js["attenuation_db"][0] < 120.0           # not the 262 dB numerical floor
    q = cli("fxlms", "--concept", "c4", "--duration-s", "0.3", "--snr-err-db", "inf", "--json")
    jq = json.loads(q.stdout)
    assert jq["residual_floor"].startswith("numerical") and jq["attenuation_db"][0] > js["attenuation_db"][0] + 20
    t = cli("fxlms", "--concept", "c4", "--duration-s", "0.3", "--snr-err-db", "inf")
    assert "numerical floor" in t.stdout


def test_predicted_floor_of_a_fast_loop_is_the_white_bin(baseline):
    """c4 at 300 Hz converges in ~0.15 s, so its notch is wider than the tail's DFT bin and the physical
    line's noise floor is the white bin of the sensor noise, 4 sigma^2/N_w (sigma^2 = uncontrolled power /
    10^(SNR/10)); the exact Lyapunov figure agrees within 1 dB."""
    js, r = fxlms_case(baseline, "c4", 300.0, duration_s=1.0, snr_err_db=40.0, keep_result=True)
    nw = CL.tail_window(len(r.tail_e), r.fs_hz, 300.0)
    white = 10 * math.log10(4 * r.rms_uncontrolled_m_s2 ** 2 / 1e4 / nw)
    assert js["residual_floor_db"][0] == pytest.approx(white, abs=1.0)


# ----------------------------------------------------------------------------- compare

@pytest.fixture(scope="module")
def short_compare():
    from avc.studies.compare import run_compare
    from avc.scenario import load_scenario

    return run_compare(load_scenario(), [300.0], duration_s=0.3, snr_err_db=40.0)


def test_compare_noise_floor_wording_only_near_the_floor(short_compare):
    cmp = short_compare
    active = [r for r in cmp.rows if r["concept"] != "absorber"]
    for r in active:
        assert r["at_floor"] == (r["residual_db"] - r["residual_floor_db"] <= 3.0)
    n_floor = sum(r["at_floor"] for r in active)
    floor_v = [v for v in cmp.verdicts if "down to the sensor-noise floor" in v]
    assert len(floor_v) == (1 if n_floor else 0)
    if n_floor:
        assert floor_v[0].startswith(f"{n_floor} of {len(active)} active runs")
    # a short run leaves some lines above their floor: each gets its own statement with the gap in dB
    above = [r for r in active if not r["at_floor"]]
    assert above, "0.3 s should leave at least one line above its noise floor"
    for r in above:
        v = [s for s in cmp.verdicts if s.startswith(f"{_short(r['concept'])} at {r['mesh_hz']:.4g} Hz:")]
        assert len(v) == 1 and f"{r['above_floor_db']:.0f} dB above the predicted noise floor" in v[0]
        assert "at the sensor-noise floor" not in v[0]


def _short(c):
    from avc.studies.compare import SHORT

    return SHORT[c]


def test_compare_absorber_on_its_tuning_mode(short_compare, baseline):
    """The default absorber target is the gear-pair torsion mode; a mesh frequency on that mode joins the
    fixed points, and the absorber row there comes from the same rotor model: its bare-rotor level is
    the active concepts' uncontrolled level (baseline plant), its residual the absorber study's."""
    from avc.studies.absorber_rotor import _builder, absorber_rotor_study

    cmp = short_compare
    f_t = _builder(baseline, "torsion").target_f_hz
    assert 185.0 < f_t < 192.3                      # the 192.3 Hz mode, lowered by the 20 g on the gear
    assert cmp.settings["absorber_target"] == "torsion" and cmp.settings["absorber_point_hz"] == f_t
    assert cmp.settings["mesh_hz"] == [f_t, 300.0]
    ab = [r for r in cmp.rows if r["concept"] == "absorber" and r["on_absorber_tuning"]]
    assert len(ab) == 1 and ab[0]["mesh_hz"] == f_t
    c4 = next(r for r in cmp.rows if r["concept"] == "c4" and r["mesh_hz"] == f_t)
    # (0.01 dB: after 0.3 s the lightly damped torsion mode's start-up transient is not quite gone)
    assert ab[0]["uncontrolled_db"] == pytest.approx(c4["uncontrolled_db"], abs=0.01)
    alone = absorber_rotor_study(baseline, "torsion", [f_t], transient=False)["points"][0]
    assert ab[0]["residual_db"] == pytest.approx(alone["housing_with_db"], abs=1e-9)
    assert ab[0]["attenuation_vs_locked_db"] == pytest.approx(alone["attenuation_vs_locked_db"], abs=1e-9)
    assert ab[0]["attenuation_db"] == pytest.approx(alone["attenuation_vs_no_mass_db"], abs=1e-9)
    assert any("where it can work" in v for v in cmp.verdicts)


def test_verdict_names_lines_by_frequency_and_reports_every_sensor():
    """Lines that are not whole orders of the first are named by their frequency (not 'h3.5'); with
    several error sensors the verdict reports each one's lines, by the plant's output names, in words."""
    from avc.engine.metrics import line_names

    assert line_names([1.0, 2.0, 3.0], 150.0) == ["h1", "h2", "h3"]
    assert line_names([1.0, 3.5], 150.0) == ["150 Hz", "525 Hz"]
    js = fxlms_case(__import__("avc").load_scenario(), "c4", 300.0, duration_s=0.5, sensors=("housing", "dvn4.uz"))
    att = [s["attenuation_db"][0] for s in js["sensors"]]
    assert att[0] < -1.0 < 1.0 < att[1]           # one sensor louder, the other quieter: both named
    tail = js["verdict"].split("per error sensor (each line against no control): ")[1]
    assert tail == f"housing_acc: louder by {-att[0]:.1f} dB; dvn4.uz_acc: quieter by {att[1]:.1f} dB"
    assert js["not_converged_why"][0].startswith("housing_acc: amplified: the line is louder by")


def test_a_normalised_run_has_the_floor_of_the_plain_run_at_its_effective_step(baseline):
    """On tones the normalised narrowband step is mu_bar / (eps + |Shat|^2), a constant: a normalised run
    with mu_bar = mu (eps + |Shat|^2) is the plain run at mu, sample for sample, and its predicted noise
    floor is the same figure (within 1e-9 dB; it was 15 dB lower when the theory took mu_bar for the step)."""
    from avc.engine.paths import secondary_path
    from avc.engine.rotor import rotor_loop
    from avc.studies.fxlms import fxlms_case
    from controllers.fxlms import FxLMSConfig

    plain = fxlms_case(baseline, "c4", 300.0, duration_s=1.0, snr_err_db=20.0)
    s = secondary_path(rotor_loop(baseline, "c4", 300.0, 1.0).plant, [300.0], baseline.time.delay_samples)[0, 0, 0]
    norm = fxlms_case(baseline, "c4", 300.0, duration_s=1.0, snr_err_db=20.0, normalized=True,
                      mu=plain["mu"] * (FxLMSConfig().eps + abs(s) ** 2))
    assert norm["residual_db"][0] == pytest.approx(plain["residual_db"][0], abs=1e-9)
    assert norm["residual_floor_db"][0] == pytest.approx(plain["residual_floor_db"][0], abs=1e-9)
