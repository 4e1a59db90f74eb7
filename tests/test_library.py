"""avc as a library on any linear plant (issue 9): python-control / scipy systems, modal data, the
textbook fixed point of FxLMS, and the README's example."""
import math
import re
from pathlib import Path

import control
import numpy as np
import pytest
from scipy import signal

import avc
from avc.errors import InputError

FS = 20_000.0
F0 = 230.0


def _two_mode_ss():
    """Two modes (120 and 410 Hz), inputs [disturbance, actuator], one acceleration-like output."""
    w1, w2, z = 2 * np.pi * 120.0, 2 * np.pi * 410.0, 0.04
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag([w1 ** 2, w2 ** 2]), -np.diag([2 * z * w1, 2 * z * w2])]])
    B = np.array([[0, 0], [0, 0], [1.0, 0.3], [0.4, 1.0]])
    C = np.array([[1.0, -0.7, 0.0, 0.0]]) * 1e3
    return control.ss(A, B, C, np.zeros((1, 2)))


def _tone(n, f=F0, fs=FS):
    return np.cos(2 * np.pi * f * np.arange(n) / fs)


def _line(x, f=F0, fs=FS, n_tail=4000):
    """Complex amplitude of the line at f over the last n_tail samples (whole periods at 20 kHz/230 Hz:
    4000 samples = 46 periods)."""
    t = np.arange(len(x))[-n_tail:]
    return 2.0 / n_tail * np.sum(x[-n_tail:] * np.exp(-2j * np.pi * f * t / fs))


def _expected_command(plant, f=F0):
    """-P/H d at the line: the textbook cancelling command for a held (ZOH) disturbance of unit
    amplitude, P and H the ZOH responses of the error to the disturbance and to the applied command."""
    H = plant.frequency_response([f])[0]
    return -H[0, 0] / H[0, 1]


@pytest.fixture(scope="module")
def plants():
    sys_c = _two_mode_ss()
    p_c = avc.Plant.from_statespace(sys_c, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    sys_d = control.c2d(sys_c, 1 / FS, "zoh")
    p_d = avc.Plant.from_statespace(sys_d, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    # the same plant as modal data (modal participation from the ss: B rows 2, 3 per unit modal mass)
    w = 2 * np.pi * np.array([120.0, 410.0])
    p_m = avc.Plant.from_modal(w, 0.04, np.array([[1.0, 0.4], [0.3, 1.0]]), np.array([[1.0, -0.7]]) * 1e3, FS,
                               output="disp")
    p_m = p_m.select(disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    return {"continuous": p_c, "discrete": p_d, "modal": p_m}


@pytest.mark.parametrize("form", ["narrowband", "fir"])
@pytest.mark.parametrize("kind", ["continuous", "discrete", "modal"])
def test_converged_command_is_minus_p_over_s(plants, kind, form):
    """A tone disturbance d = cos(2 pi 230 t): the converged command equals -P/S d at that frequency
    within 0.5 % (measured < 1e-6), and the line is cancelled (> 60 dB). The FIR form's default bound is
    conservative (half the narrowband equivalent per tap), so it runs 3 s at 0.9 of it (at 0.3 it needs
    8 s for 1e-6)."""
    pl = plants[kind]
    n = 40_000 if form == "narrowband" else 60_000
    run = avc.fxlms(pl, disturbance=_tone(n), form=form, frequencies_hz=[F0], taps=16 if form == "fir" else None,
                    mu_fraction=0.3 if form == "narrowband" else 0.9)
    assert run.command.shape == (n, 1) and run.error.shape == (n, 1)
    u = _line(run.command[:, 0])
    want = _expected_command(pl)
    assert abs(u / want - 1) < 5e-3, (u, want)
    assert run.attenuation_db[0] > 60.0


def test_the_three_descriptions_are_the_same_plant(plants):
    """The continuous state space, its ZOH discretisation and the modal data give the same discrete FRF
    (so the same loop): to 1e-9 relative."""
    f = np.array([50.0, F0, 600.0, 3000.0])
    h = {k: p.frequency_response(f) for k, p in plants.items()}
    for k in ("discrete", "modal"):
        assert np.max(np.abs(h[k] - h["continuous"])) < 1e-9 * np.max(np.abs(h["continuous"]))


def test_transfer_function_and_repeated_pole_plants(plants):
    """A transfer-function plant (one path each for disturbance and actuator) and a plant with a repeated
    but non-defective pole (two identical decoupled modes) both converge to -P/S; a defective one (a
    double integrator as a state space) is refused with a message that says so."""
    wn, z = 2 * np.pi * 300.0, 0.05
    den = [1, 2 * z * wn, wn ** 2]
    tf = control.tf([[[wn ** 2], [0.5 * wn ** 2]]], [[den, den]])       # 1 output, 2 inputs
    p = avc.Plant.from_statespace(tf, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    run = avc.fxlms(p, disturbance=_tone(30_000), form="narrowband", frequencies_hz=[F0])
    assert abs(_line(run.command[:, 0]) / _expected_command(p) - 1) < 5e-3
    A = np.kron(np.eye(2), np.array([[0, 1], [-wn ** 2, -2 * z * wn]]))
    B = np.array([[0, 0], [1.0, 0.2], [0, 0], [0.5, 1.0]])
    rep = control.ss(A, B, [[1.0, 0, -0.3, 0]], [[0, 0]])
    pr = avc.Plant.from_statespace(rep, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    run = avc.fxlms(pr, disturbance=_tone(30_000), form="narrowband", frequencies_hz=[F0])
    assert abs(_line(run.command[:, 0]) / _expected_command(pr) - 1) < 5e-3
    dbl = control.ss([[0, 1], [0, 0]], [[0, 0], [1, 1]], [[1, 0]], [[0, 0]])
    with pytest.raises(ValueError, match="defective"):
        avc.Plant.from_statespace(dbl, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    lti = signal.lti(*control.ssdata(_two_mode_ss()))
    pl = avc.Plant.from_statespace(lti, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    assert np.allclose(pl.frequency_response([F0]), plants["continuous"].frequency_response([F0]), rtol=1e-9)


def test_first_updates_are_the_textbook_steps(plants):
    """The first updates of the narrowband form from zero weights, by hand. The error follows
    e = d + S u: at n = 0 and 1 the command is still in the delay line, so e(n) is the disturbance path
    alone: e(0) = 0 (no feedthrough), e(1) = h_d(1) d(0) (the held input's impulse response). The
    filtered references are r_hat(n) = (Re Shat cos wn - Im Shat sin wn, Im Shat cos wn + Re Shat sin wn)
    with Shat = z^-1 H (the delay), and w(n+1) = w(n) - mu e(n) r_hat(n). The recorded weights agree to
    1e-12 relative."""
    pl = plants["continuous"]
    d = _tone(50)
    run = avc.fxlms(pl, disturbance=d, form="narrowband", frequencies_hz=[F0], weight_every=1)
    hd = pl.impulse_response(3, 0, 0)
    assert run.error[0, 0] == 0.0 and run.error[1, 0] == pytest.approx(hd[1] * d[0], rel=1e-12)
    s_hat = pl.frequency_response([F0])[0, 0, 1] * np.exp(-2j * np.pi * F0 / FS)
    w = np.zeros(2)
    for n in range(2):
        wn = 2 * np.pi * F0 * n / FS
        r = np.array([s_hat.real * np.cos(wn) - s_hat.imag * np.sin(wn), s_hat.imag * np.cos(wn) + s_hat.real * np.sin(wn)])
        w = w - run.mu * run.error[n, 0] * r
        np.testing.assert_allclose(run.weight_history[n, 0], w, rtol=1e-12, atol=1e-300)
    assert np.any(w != 0)


def test_model_as_gains_fir_and_plant(plants):
    """The model given as per-line gains or as another Plant gives the same converged command as "exact"
    (1e-6), as a 64-tap FIR the same within 1e-4; a model with the wrong sign is refused before running
    (the 90-degree rule)."""
    pl = plants["continuous"]
    d = _tone(40_000)
    ref = _line(avc.fxlms(pl, disturbance=d, form="narrowband", frequencies_hz=[F0]).command[:, 0])
    H = pl.frequency_response([F0])[0, 0, 1] * np.exp(-2j * np.pi * F0 / FS)
    for model in (np.array([[[H]]]), pl):
        u = _line(avc.fxlms(pl, disturbance=d, form="narrowband", frequencies_hz=[F0], model=model).command[:, 0])
        assert abs(u / ref - 1) < 1e-6
    # a 64-tap FIR of the secondary path (its truncation is a small model error at the line: the fixed
    # point does not depend on the model, only the rate does), the references filtered through it
    ir = pl.impulse_response(64, 1, 0, delay_samples=1)
    u = _line(avc.fxlms(pl, disturbance=d, form="narrowband", frequencies_hz=[F0], model=ir).command[:, 0])
    assert abs(u / ref - 1) < 1e-4
    with pytest.raises(avc.StabilityError):
        avc.fxlms(pl, disturbance=d, form="narrowband", frequencies_hz=[F0], model=np.array([[[-H]]]))


@pytest.mark.parametrize("kw,match", [
    (dict(form="iir"), "form"), (dict(frequencies_hz=[]), "frequencies_hz"),
    (dict(frequencies_hz=[20_000.0]), "fs/2"), (dict(model="identified"), "model"),
    (dict(mu_fraction=1.5), "mu_fraction"), (dict(initial_weights=np.ones(5)), "initial_weights"),
])
def test_bad_input_names_the_parameter(plants, kw, match):
    args = dict(disturbance=_tone(1000), form="narrowband", frequencies_hz=[F0])
    args.update(kw)
    with pytest.raises(InputError, match=match):
        avc.fxlms(plants["continuous"], **args)


def test_leakage_that_flips_the_weights_is_refused(plants):
    """Every update multiplies the weights by 1 - mu beta: at mu beta >= 1 that factor is <= 0 and the
    weights flip sign every sample (a run that diverged at once before this check). Refused, naming the
    leakage and its limit 1/mu; just below the limit the run goes (and stays finite)."""
    pl = plants["continuous"]
    args = dict(disturbance=_tone(4000), form="narrowband", frequencies_hz=[F0])
    mu = avc.fxlms(pl, **args).mu
    with pytest.raises(InputError, match=r"leak.*below 1/mu = " + re.escape(f"{1.0 / mu:.3g}")):
        avc.fxlms(pl, leak=1.0 / mu, **args)
    run = avc.fxlms(pl, leak=0.5 / mu, **args)
    assert not run.diverged and np.all(np.isfinite(run.weights))


def test_result_to_json_and_exports():
    import json

    assert {"Plant", "fxlms", "rotor_plant", "load_scenario", "fxlms_case", "concept_study", "compare", "sweep",
            "AvcError"} <= set(avc.__all__)
    assert all(callable(getattr(avc, n)) for n in ("compare", "sweep", "concept_study", "fxlms_case"))
    p = avc.rotor_plant(avc.load_scenario(), "c4")
    assert p.input_names == ("te", "c4") and p.n_blocks == 75
    pl = avc.Plant.from_statespace(_two_mode_ss(), fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1],
                                   error_outputs=[0])
    run = avc.fxlms(pl, disturbance=_tone(4000), form="narrowband", frequencies_hz=[F0])
    js = json.loads(run.to_json())
    assert js["frequencies_hz"] == [F0] and js["n_actuators"] == 1 and len(js["weights"][0]) == 2


def test_readme_example_runs():
    """The README's library example, executed as written (its asserts included)."""
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python example"
    ns = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)
    assert "run" in ns and ns["run"].attenuation_db[0] > 40.0


def test_repr_is_one_short_line():
    """repr(FxLMSRun) names the form, the run's shape, its lines and attenuation on one line of at most
    200 characters (it was 41 kB of arrays); the numbers are the run's."""
    import control

    import avc

    wn, z, fs = 2 * np.pi * 200.0, 0.05, 20_000
    sys_ = control.ss([[0, 1], [-wn ** 2, -2 * z * wn]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    plant = avc.Plant.from_statespace(sys_, fs_hz=fs, disturbance_inputs=[0], actuator_inputs=[1],
                                      error_outputs=[0])
    d = np.cos(2 * np.pi * 150.0 * np.arange(fs) / fs)
    run = avc.fxlms(plant, disturbance=d, form="fir", taps=16, frequencies_hz=[150.0])
    text = repr(run)
    assert "\n" not in text and len(text) <= 200, text
    assert text.startswith("FxLMSRun(form='fir', samples=20000, actuators=1, sensors=1, lines_hz=[150]")
    assert f"attenuation_db=[{run.attenuation_db[0]:.1f}]" in text and "diverged=False" in text


def test_time_vector_and_uncontrolled_error_beside_the_run():
    """FxLMSRun.time_s is the samples' time; uncontrolled_error is the plant's response to the same
    disturbance without control: equal to python-control's forced response of the ZOH model (an
    independent reference) within 1e-9 of its peak; it is computed only when asked for."""
    import control

    import avc

    wn, z, fs = 2 * np.pi * 200.0, 0.05, 20_000
    sys_ = control.ss([[0, 1], [-wn ** 2, -2 * z * wn]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    plant = avc.Plant.from_statespace(sys_, fs_hz=fs, disturbance_inputs=[0], actuator_inputs=[1],
                                      error_outputs=[0])
    n = 4000
    d = np.cos(2 * np.pi * 150.0 * np.arange(n) / fs) + 0.3 * np.sin(2 * np.pi * 410.0 * np.arange(n) / fs)
    run = avc.fxlms(plant, disturbance=d, form="fir", taps=16, frequencies_hz=[150.0, 410.0])
    assert run._pending._result is None            # nothing but the loop has run yet
    np.testing.assert_allclose(run.time_s, np.arange(n) / fs, rtol=0, atol=0)
    u0 = run.uncontrolled_error
    assert u0.shape == run.error.shape == (n, 1)
    dsys = control.c2d(control.ss(sys_.A, sys_.B[:, :1], sys_.C, sys_.D[:, :1]), 1.0 / fs, "zoh")
    ref = control.forced_response(dsys, U=d).outputs
    np.testing.assert_allclose(u0[:, 0], ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
    # beside each other they show the control at work: the last tenth is quieter with it
    assert np.sqrt(np.mean(run.error[-400:] ** 2)) < 0.5 * np.sqrt(np.mean(u0[-400:] ** 2))


def test_default_weight_history_is_decimated_and_equals_the_explicit_one():
    """A default run keeps about WEIGHT_RECORDS weight vectors, not one per sample: the same records
    as weight_every = ceil(N / WEIGHT_RECORDS), bit for bit; weight_every=1 keeps every sample's."""
    import control

    import avc
    from avc.api import WEIGHT_RECORDS

    wn, z, fs = 2 * np.pi * 200.0, 0.05, 20_000
    sys_ = control.ss([[0, 1], [-wn ** 2, -2 * z * wn]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    plant = avc.Plant.from_statespace(sys_, fs_hz=fs, disturbance_inputs=[0], actuator_inputs=[1],
                                      error_outputs=[0])
    n = 40_000
    d = np.cos(2 * np.pi * 150.0 * np.arange(n) / fs)
    default = avc.fxlms(plant, disturbance=d, form="fir", taps=32, frequencies_hz=[150.0])
    every = -(-n // WEIGHT_RECORDS)
    explicit = avc.fxlms(plant, disturbance=d, form="fir", taps=32, frequencies_hz=[150.0], weight_every=every)
    full = avc.fxlms(plant, disturbance=d, form="fir", taps=32, frequencies_hz=[150.0], weight_every=1)
    assert every == 40 and WEIGHT_RECORDS <= default.weight_history.shape[0] <= WEIGHT_RECORDS + 1
    assert np.array_equal(default.weight_history, explicit.weight_history)
    assert full.weight_history.shape[0] >= n
    np.testing.assert_array_equal(full.weight_history[::every][:default.weight_history.shape[0]],
                                  default.weight_history)
