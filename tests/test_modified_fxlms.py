"""The modified FxLMS (docs/fxlms.rst): with the exact model its weights are plain LMS on (r_hat, d) computed
here with numpy; its bound 2/|Shat|^2, its time constants and its phase-error edge against runs; the model's
length and the line factor that carries a model error; the rotor's bound ratio; the benchmark's verdict
against the numbers it quotes. (Kernel against twin: tests/test_engine.py, the "modified" cases.)"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

import avc
from avc.engine.arrays import loop_arrays
from avc.engine.modified import TAIL_L1, line_factor, model_length, modified_mu_max
from avc.engine.paths import secondary_path
from avc.studies import controller_theory as th

FS, F, DC = 20_000.0, 300.0, 20      # a long computational delay: 20 samples
OM = 2 * np.pi * F / FS


def _one_mode(f_hz, zeta):
    """One mode read as displacement; inputs (disturbance, actuator), the actuator's static gain 1."""
    import control

    wn = 2 * np.pi * f_hz
    sys = control.ss([[0, 1], [-wn ** 2, -2 * zeta * wn]], [[0, 0], [wn ** 2, 0.5 * wn ** 2]], [[1, 0]], [[0, 0]])
    return avc.Plant.from_statespace(sys, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])


@pytest.fixture(scope="module")
def damped():
    """A well-damped mode above the line (zeta 0.7 at 2 kHz): the path's transients die within ~20 samples, so
    the weights show the loop's own adaptation."""
    return _one_mode(2000.0, 0.7)


def _tone(n):
    return np.cos(OM * np.arange(n) + 0.3)


def _run(plant, mu, model=None, n=20_000, **kw):
    s = secondary_path(plant, [F], DC).ravel()[0]
    gains = np.array([[[s if model is None else model]]])
    return avc.fxlms(plant, disturbance=_tone(n), form="narrowband", frequencies_hz=[F], modified=True, mu=mu,
                     delay_samples=DC, model=gains, weight_every=1, check_stability=False, **kw)


def _weight_tau(run):
    """The weight error's time constant [samples]: a line fitted to ln|w(n) - w_final| from 1 to 10 nepers below
    its start."""
    err = np.linalg.norm(run.weight_history[:, 0, :] - run.weights[0], axis=1)
    lg = np.log(err + 1e-300)
    i0 = int(np.argmax(lg < lg[0] - 1.0))
    i1 = int(np.argmax(lg < lg[0] - 10.0)) if np.any(lg < lg[0] - 10.0) else len(lg)
    return -1.0 / np.polyfit(np.arange(i0, i1), lg[i0:i1], 1)[0]


def test_exact_model_weights_are_plain_lms_on_the_filtered_reference():
    """With the exact model, d_hat = d and e_mod = d + w . r_hat: the weights of the run equal a numpy LMS on
    (r_hat, d), r_hat the cos/sin filtered through the model's FIR (the plant's impulse response, M taps) and d
    the disturbance's response through the plant's own impulse response, to 1e-12 of the weights (round-off:
    the mode, zeta 0.9 at 5 kHz, leaves a cut tail below 1e-20 after the model's 64 taps)."""
    damped = _one_mode(5000.0, 0.9)
    n = 3000
    s = secondary_path(damped, [F], DC).ravel()[0]
    mu = 0.05 * modified_mu_max([s])
    run = _run(damped, mu, n=n)
    M = model_length(damped, DC)
    shat = damped.impulse_response(M, 1, 0, DC)
    t = np.arange(n)
    c, sn = np.cos(OM * t), np.sin(OM * t)
    r = np.stack([np.convolve(shat, c)[:n], np.convolve(shat, sn)[:n]], axis=1)        # (n, 2)
    d = np.convolve(damped.impulse_response(n, 0, 0, 0), _tone(n))[:n]
    w = np.zeros(2)
    hist = np.zeros((n, 2))
    for k in range(n):
        w = w - mu * (d[k] + w @ r[k]) * r[k]
        hist[k] = w
    got = run.weight_history[:n, 0, :]      # (row k: the weights after sample k's update)
    assert M == 64 and np.sum(np.abs(damped.impulse_response(4 * M, 1, 0, DC)[M:])) < 1e-20
    assert np.max(np.abs(got - hist)) <= 1e-12 * np.max(np.abs(hist))
    # not the FxLMS weights: the same plant and mu with e in place of e_mod differ at the first sample they adapt
    assert np.max(np.abs(got - hist)) < 1e-3 * np.max(np.abs(got - _plain_fxlms_weights(damped, mu, n)))


def _plain_fxlms_weights(plant, mu, n):
    s = secondary_path(plant, [F], DC).ravel()[0]
    run = avc.fxlms(plant, disturbance=_tone(n), form="narrowband", frequencies_hz=[F], mu=mu, delay_samples=DC,
                    model=np.array([[[s]]]), weight_every=1, check_stability=False)
    return run.weight_history[:n, 0, :]


def test_the_exact_bound_is_two_over_shat_squared_whatever_the_delay(damped):
    """mu_max = 2/|Shat|^2 (Jury on z^2 - (2 - mu|Shat|^2) cos(w) z + 1 - mu|Shat|^2): the run at 0.95 of it
    converges (slowly: its roots are 0.9998 and -0.900), at 1.05 it diverges (-1.100 and 1.0002); the FxLMS
    bound with the 20-sample delay is far below it."""
    s = secondary_path(damped, [F], DC).ravel()[0]
    run = avc.fxlms(damped, disturbance=_tone(4000), form="narrowband", frequencies_hz=[F], modified=True,
                    delay_samples=DC)
    assert run.mu_max == pytest.approx(2.0 / abs(s) ** 2, rel=1e-5)    # (the model's cut tail: 8e-9 here)
    assert th.modified_exact_radius(0.999 * run.mu_max, abs(s) ** 2, OM) < 1.0 < \
        th.modified_exact_radius(1.001 * run.mu_max, abs(s) ** 2, OM)
    ok, bad = _run(damped, 0.95 * run.mu_max, n=6000), _run(damped, 1.05 * run.mu_max, n=6000)
    assert not ok.diverged and ok.attenuation_db[0] > 40.0
    assert bad.diverged
    fx = avc.fxlms(damped, disturbance=_tone(4000), form="narrowband", frequencies_hz=[F], delay_samples=DC)
    assert run.mu_max / fx.mu_max > 10.0     # measured 17.3 at 20 samples of delay


@pytest.mark.parametrize("frac, small_mu_ok", [(0.01, True), (0.05, True), (0.2, False)])
def test_exact_model_time_constant(damped, frac, small_mu_ok):
    """The weight error decays as the larger root of the quadratic above (within 5 %); for small mu that is
    tau = 2/(mu |Shat|^2) samples (within 20 %). At 0.2 of the bound the roots are real and the loop is
    ten times slower than the small-mu formula: the two weights adapt only as fast as the references rotate."""
    s = secondary_path(damped, [F], DC).ravel()[0]
    mu = frac * modified_mu_max([s])
    tau = _weight_tau(_run(damped, mu))
    exact = -1.0 / math.log(th.modified_exact_radius(mu, abs(s) ** 2, OM))
    small = 2.0 / (mu * abs(s) ** 2)
    assert tau == pytest.approx(exact, rel=0.05)
    assert bool(abs(tau / small - 1.0) <= 0.2) is small_mu_ok
    radius, adapt = th.modified_loop_poles(loop_arrays(damped), [OM], [s], [1.0], mu, DC)
    assert adapt == pytest.approx(th.modified_exact_radius(mu, abs(s) ** 2, OM), rel=1e-9)


@pytest.mark.parametrize("phi_deg, frac", [(30.0, 0.01), (30.0, 0.05), (60.0, 0.01)])
def test_phase_error_time_constant_is_the_exact_loops_pole(damped, phi_deg, frac):
    """With a phase error d_hat carries (S - Shat) * u, the delay is back in the loop: the weight error decays as
    the adaptation pole of the modified loop's state matrix (within 20 %), slower than the small-mu a cos(phi)
    says where mu is not small."""
    s = secondary_path(damped, [F], DC).ravel()[0]
    r = np.exp(-1j * math.radians(phi_deg))
    mu = frac * modified_mu_max([s])
    radius, adapt = th.modified_loop_poles(loop_arrays(damped), [OM], [s * r], line_factor([r], [OM]), mu, DC)
    assert radius < 1.0
    run = _run(damped, mu, model=s * r)
    assert not run.diverged
    assert _weight_tau(run) == pytest.approx(-1.0 / math.log(adapt), rel=0.2)


def test_phase_error_edge_is_the_exact_loops(damped):
    """At 0.05 of the exact bound the modified loop's edge is far below 90 deg (57.5 deg with 20 samples of
    delay): runs 20 % inside it converge, 20 % outside they diverge."""
    s = secondary_path(damped, [F], DC).ravel()[0]
    mu = 0.05 * modified_mu_max([s])
    edge = th.modified_edge_deg(loop_arrays(damped), OM, s, mu, DC)
    assert 40.0 < edge < 80.0
    inside = _run(damped, mu, model=s * np.exp(-1j * math.radians(0.8 * edge)))
    outside = _run(damped, mu, model=s * np.exp(-1j * math.radians(1.2 * edge)), n=40_000)
    assert not inside.diverged and inside.attenuation_db[0] > 60.0
    assert outside.diverged


def test_line_factor_puts_the_model_error_exactly_at_the_lines():
    """P(e^{j w_h}) = ratio_h at each line (1e-12); for one line and a phase error, the closed form
    beta = sin(phi)/sin(w), alpha = cos(phi) - beta cos(w)."""
    phi = math.radians(60.0)
    p = line_factor([np.exp(-1j * phi)], [OM])
    beta = math.sin(phi) / math.sin(OM)
    assert p == pytest.approx([math.cos(phi) - beta * math.cos(OM), beta], rel=1e-12)
    om = np.array([0.1, 0.25, 0.9])
    ratios = np.array([0.5 * np.exp(-0.3j), 2.0 * np.exp(1.2j), np.exp(-2.0j)])
    q = line_factor(ratios, om)
    got = np.exp(-1j * np.outer(om, np.arange(len(q)))) @ q
    assert np.max(np.abs(got - ratios)) < 1e-12


def test_the_model_length_cuts_a_negligible_tail():
    """M is the first power of two whose l1 tail is at most TAIL_L1 of the response's l1 norm (measured on a
    response four times longer); M/2 is not enough. A lightly damped mode (zeta 0.05 at 200 Hz) needs thousands
    of taps."""
    p = _one_mode(200.0, 0.05)
    M = model_length(p, DC)
    ir = np.abs(p.impulse_response(4 * M, 1, 0, DC))
    assert ir[M:].sum() <= TAIL_L1 * ir.sum() < ir[M // 2:].sum()
    assert M >= 2048


def test_modified_is_refused_outside_the_narrowband_form(damped):
    with pytest.raises(avc.InputError) as exc:
        avc.fxlms(damped, disturbance=_tone(4000), form="fir", frequencies_hz=[F], modified=True)
    assert exc.value.parameter == "modified"
    with pytest.raises(avc.InputTypeError) as exc:
        avc.fxlms(damped, disturbance=_tone(4000), form="narrowband", frequencies_hz=[F], modified="yes")
    assert exc.value.parameter == "modified"


# ------------------------------------------------------------------------------------------------ the rotor
@pytest.fixture(scope="module")
def rotor_bench():
    return avc.controller_benchmark(avc.load_scenario(), ["fxlms-nb", "mfxlms-nb"], ["nominal", "phase-60"],
                                    quick=True, edges=False)


def test_rotor_bounds_and_the_benchmark_verdict(rotor_bench):
    """On the rotor (c4, 300 Hz, one sample of computational delay but a resonant path) the modified update's
    bound is 2/|S|^2 (to 1e-5: the model's cut tail) and about 100 times the FxLMS bound; each variant runs at
    0.1 of its own bound. The verdict quotes the cells' own time constants and their ratio."""
    from avc.engine.rotor import rotor_loop
    from avc.report.controllers import _predicted_tau as rep_tau
    from avc.report.controllers import update_verdicts

    scn = avc.load_scenario()
    rl = rotor_loop(scn, "c4", 300.0, 0.5, None, None)
    s = secondary_path(rl.plant, [300.0], scn.time.delay_samples).ravel()[0]
    fx, mod = rotor_bench.cell("fxlms-nb", "nominal"), rotor_bench.cell("mfxlms-nb", "nominal")
    assert mod.mu_max == pytest.approx(2.0 / abs(s) ** 2, rel=1e-5)
    assert mod.mu == pytest.approx(0.1 * mod.mu_max, rel=1e-12) and fx.mu == pytest.approx(0.1 * fx.mu_max, rel=1e-12)
    assert mod.mu_max / fx.mu_max > 50.0          # measured 99.9
    lines = update_verdicts(rotor_bench)
    assert len(lines) == 2
    for line, cond in zip(lines, ("nominal", "phase-60")):
        a, b = rotor_bench.cell("mfxlms-nb", cond), rotor_bench.cell("fxlms-nb", cond)
        m = re.match(r"mfxlms-nb converges (\d+\.\d)x faster than fxlms-nb at " + cond + r" .*time constant "
                     r"(\S+) s against (\S+) s", line)
        assert m, line
        assert float(m.group(2)) == pytest.approx(a.tau_fit_s, rel=5e-3)
        assert float(m.group(3)) == pytest.approx(b.tau_fit_s, rel=5e-3)
        assert float(m.group(1)) == pytest.approx(b.tau_fit_s / a.tau_fit_s, abs=0.051)
        pred = rep_tau(a)
        rt = b.tau_eigen_s / pred
        assert f"predict {rt:.1f}x faster" in line if rt >= 1.0 else f"predict {1.0 / rt:.1f}x slower" in line


def test_cli_modified_runs_at_its_bound_and_refuses_the_fir_form():
    """``avc fxlms --modified``: the bound it reports is 2/|S|^2 of the rotor's path (1e-5: the model's cut tail);
    with the FIR form or a broadband reference it is refused in one line, exit 2."""
    import json

    from conftest import run_cli

    r = run_cli("fxlms", "--concept", "c4", "--modified", "--duration-s", "0.1", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    scn = avc.load_scenario()
    from avc.engine.rotor import rotor_loop

    s = secondary_path(rotor_loop(scn, "c4", 300.0, 0.1, None, None).plant, [300.0], scn.time.delay_samples)
    assert js["mu_max"] == pytest.approx(2.0 / abs(s.ravel()[0]) ** 2, rel=1e-5)
    text = run_cli("fxlms", "--concept", "c4", "--modified", "--duration-s", "0.1")
    assert text.returncode == 0 and "modified narrowband FxLMS" in text.stdout.splitlines()[0]
    for extra in (("--form", "fir"), ("--form", "fir", "--reference", "te")):
        bad = run_cli("fxlms", "--concept", "c4", "--modified", "--duration-s", "0.1", *extra)
        assert bad.returncode == 2 and bad.stderr.startswith("avc fxlms: error: --modified: ")
        assert len(bad.stderr.strip().splitlines()) == 1
