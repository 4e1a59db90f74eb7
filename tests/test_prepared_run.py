"""A run's set-up kept on the plant (avc.engine.loop: the "prepared run" of a configuration whose
set-up does not depend on the drive's samples): a second run with the same configuration on new
samples reuses it and gives, bit for bit, what the same run gives on a fresh copy of the plant (nothing
kept); any changed argument gets a set-up of its own; runs whose set-up depends on the samples (sensor
noise, identification, exact tones) are never kept."""
import dataclasses

import control
import numpy as np
import pytest

import avc
import avc.engine.loop as engine_loop

FS = 20_000.0


@pytest.fixture(scope="module")
def plant():
    w1, w2, z = 2 * np.pi * 120.0, 2 * np.pi * 410.0, 0.04
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag([w1 ** 2, w2 ** 2]), -np.diag([2 * z * w1, 2 * z * w2])]])
    sys = control.ss(A, [[0, 0], [0, 0], [1.0, 0.3], [0.4, 1.0]], [[1e3, -7e2, 0, 0]], [[0, 0]])
    return avc.Plant.from_statespace(sys, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])


def _d(amp=1.0, f=230.0, n=8000, phase=0.0):
    return amp * np.cos(2 * np.pi * f * np.arange(n) / FS + phase)


def _prepared(p):
    return [k for k in p.__dict__.get("_memo", {}) if k[0] == "prepared run"]


def _same(a, b):
    for x, y in ((a.error, b.error), (a.command, b.command), (a.weights, b.weights),
                 (a.weight_history, b.weight_history)):
        assert np.array_equal(x, y)
    assert a.mu == b.mu and a.attenuation_db == b.attenuation_db


CASES = [dict(form="narrowband"), dict(form="fir", taps=16), dict(form="narrowband", mu_fraction=0.1),
         dict(form="narrowband", leak=1e-9), dict(form="narrowband", normalized=True),
         dict(form="narrowband", initial_weights=[[1e-4, -2e-4]]), dict(form="narrowband", weight_every=7),
         dict(form="narrowband", delay_samples=2)]


@pytest.mark.parametrize("kw", CASES, ids=[",".join(f"{k}={v}" for k, v in c.items()) for c in CASES])
def test_kept_set_up_gives_the_fresh_plants_run(plant, kw):
    """Second run on new samples (another amplitude and phase): bit for bit the run on a fresh copy of
    the plant, and one set-up kept for the two runs."""
    p = dataclasses.replace(plant)
    first = avc.fxlms(p, disturbance=_d(), frequencies_hz=[230.0], **kw)
    assert len(_prepared(p)) == 1
    again = avc.fxlms(p, disturbance=_d(2.5, phase=0.7), frequencies_hz=[230.0], **kw)
    assert len(_prepared(p)) == 1                   # reused, not made again
    fresh = avc.fxlms(dataclasses.replace(plant), disturbance=_d(2.5, phase=0.7), frequencies_hz=[230.0], **kw)
    _same(again, fresh)
    assert not np.array_equal(first.command, again.command)   # the new samples did reach the loop
    assert again.attenuation_db[0] > 3            # (0.4 s: the loop is on its way down)


def test_any_changed_argument_gets_its_own_set_up(plant):
    """Each argument that shapes the set-up (form, line, taps, step, leakage, length, ...) makes a new
    kept set-up; the runs equal those on fresh plants."""
    p = dataclasses.replace(plant)
    variants = [dict(), dict(mu_fraction=0.2), dict(leak=1e-9), dict(frequencies_hz=[231.0]), dict(n=6000),
                dict(form="fir"), dict(form="fir", taps=8), dict(delay_samples=2), dict(weight_every=3)]
    for i, v in enumerate(variants, 1):
        v = dict(v)
        n = v.pop("n", 8000)
        kw = {"form": "narrowband", "frequencies_hz": [230.0], **v}
        run = avc.fxlms(p, disturbance=_d(n=n), **kw)
        assert len(_prepared(p)) == i, v
        _same(run, avc.fxlms(dataclasses.replace(plant), disturbance=_d(n=n), **kw))


def test_the_divergence_guard_follows_each_runs_samples(plant, monkeypatch):
    """The kept set-up leaves the divergence limits to each run: the loop takes them from its own
    samples' running peak (1e3 x the l1 bound of the disturbance path times the peak so far), so the
    kept settings are the same for both runs and the limit reached at the end scales with the
    amplitude: x4 here."""
    seen = []
    k0 = engine_loop.loop_kernel
    def kernel(plant, signals, model, settings):
        seen.append(settings)
        return k0(plant, signals, model, settings)
    monkeypatch.setattr(engine_loop, "loop_kernel", kernel)
    p = dataclasses.replace(plant)
    for amp in (1.0, 4.0):
        avc.fxlms(p, disturbance=_d(amp), form="narrowband", frequencies_hz=[230.0])
    assert len(_prepared(p)) == 1
    a, b = seen
    assert a.g_l1.shape == (1, 1) and np.array_equal(a.g_l1, b.g_l1) and a.e_scale == b.e_scale == 1e3
    final = [st.e_lim + st.e_scale * float(st.g_l1[0, 0]) * amp for st, amp in ((a, 1.0), (b, 4.0))]
    assert final[1] == pytest.approx(4.0 * final[0], rel=1e-12) and final[0] > 0


def test_a_disturbance_that_starts_late_does_not_trip_the_causal_guard(plant):
    """The uncontrolled error up to sample n is bounded by the l1 bound times the peak of d up to n
    (y(n) depends on d up to n only): silence, then the tone, converges as the tone alone does."""
    d = _d(n=16000)
    d[:8000] = 0.0
    run = avc.fxlms(dataclasses.replace(plant), disturbance=d, form="narrowband", frequencies_hz=[230.0])
    assert not run.diverged and len(run.error) == 16000 and run.attenuation_db[0] > 40.0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("snr_err_db", [np.inf, 30.0])      # the causal guard, and the reference pass first
def test_a_non_finite_disturbance_sample_is_refused(plant, bad, snr_err_db):
    d = _d()
    d[5000] = bad
    with pytest.raises(avc.AvcError, match="disturbance: every sample must be finite"):
        avc.fxlms(dataclasses.replace(plant), disturbance=d, form="narrowband", frequencies_hz=[230.0],
                  snr_err_db=snr_err_db)


def test_sample_dependent_set_ups_are_not_kept(plant):
    """Sensor noise at an SNR needs the uncontrolled power of these samples; an identified model draws
    probe noise: neither set-up is kept."""
    p = dataclasses.replace(plant)
    avc.fxlms(p, disturbance=_d(), form="narrowband", frequencies_hz=[230.0], snr_err_db=30.0)
    avc.fxlms(p, disturbance=_d(), form="narrowband", frequencies_hz=[230.0], model=np.ones((1, 1, 1)) * 1e-3,
              check_stability=False, mu=1e-9)
    assert _prepared(p) == []
