"""Work that cannot finish or cannot fit is refused before it starts (avc.worklimits).

Each example of issue 21 is refused through the command line (exit 2, one line naming the flag, the
estimate and --allow-large) and through the library (WorkLimitError, a ValueError, parameter
"allow_large"), fast and without a large allocation (tracemalloc's peak). With allow_large the same
call passes the estimator: the step after it is replaced by a sentinel, so the huge job never runs.
The estimates are checked against closed-form counts (runs x samples, RK4 steps, cases, points) times
the stated cost constants.
"""
import math
import time
import tracemalloc

import numpy as np
import pytest

import avc
from avc import worklimits as wl
from avc.errors import WorkLimitError

SMALL_PEAK_BYTES = 64 * 2 ** 20      # what a refusal may allocate (the rotor plant, the parser)
REFUSAL_S = 1.0                      # a refusal does no work; the refused runs take hours to years


class Reached(Exception):
    """Raised by the sentinel that replaces the first step after the estimator."""


def sentinel(*a, **k):
    raise Reached


def refused_quickly(call):
    """Run ``call`` (which must raise WorkLimitError) under tracemalloc; returns the exception."""
    tracemalloc.start()
    t = time.perf_counter()
    try:
        with pytest.raises(WorkLimitError) as ei:
            call()
    finally:
        wall = time.perf_counter() - t
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert wall < REFUSAL_S, wall
    assert peak < SMALL_PEAK_BYTES, peak
    exc = ei.value
    assert isinstance(exc, ValueError) and isinstance(exc, avc.AvcError) and exc.parameter == "allow_large"
    assert "pass allow_large=True to run it anyway" in str(exc) and "\n" not in str(exc)
    return exc


def grid_spec(n_values=400, n_keys=5):
    keys = ["rotor.shaft_radius_m", "rotor.bearing_k_n_per_m", "rotor.modal_damping", "rotor.youngs_modulus_pa",
            "piezo.stiffness_n_per_m"]
    lo = {"rotor.shaft_radius_m": 5e-3, "rotor.bearing_k_n_per_m": 1e7, "rotor.modal_damping": 0.01,
          "rotor.youngs_modulus_pa": 1.9e11, "piezo.stiffness_n_per_m": 1e8}
    grid = {k: [lo[k] * (1 + 1e-4 * i) for i in range(n_values)] for k in keys[:n_keys]}
    return {"sweep": {"name": "huge", "kind": "frequency"}, "grid": {"mesh_hz": [300.0], **grid},
            "fixed": {"concept": "c3"}}


@pytest.fixture(scope="module")
def scn():
    return avc.load_scenario()


@pytest.fixture(scope="module")
def warm(scn):
    """The rotor set-up built once (a refusal's time is then the estimator's alone)."""
    from avc.engine.rotor import rotor_loop

    rotor_loop(scn, "c4", 300.0, 2.0, None)


# ---------------------------------------------------------------------- the command line
CLI_CASES = [
    (("noise", "--concept", "c4", "--seeds", "1000000000"), "--seeds 1000000000"),
    (("absorber", "simulate", "--case", "fig5", "--t-end", "100"), "--t-end 100"),
    (("concepts", "--points", "200001"), "--points 200001"),
    (("parametric", "--set", "study.points=200001"), "study.points 200001"),
]


@pytest.mark.parametrize("args,needle", CLI_CASES, ids=[" ".join(a) for a, _ in CLI_CASES])
def test_cli_refuses_in_one_line_with_the_estimate(cli, warm, args, needle):
    cli(*args)                                         # imports and set-up, once
    t = time.perf_counter()
    r = cli(*args)
    assert time.perf_counter() - t < REFUSAL_S
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and r.stdout == "", r.stderr[-1000:]
    assert needle in lines[0] and "pass --allow-large to run it anyway" in lines[0], lines[0]
    assert "about " in lines[0] and "allow_large=True" not in lines[0]


def test_cli_sweep_of_1e13_cases_is_refused(cli, tmp_path):
    import tomllib  # noqa: F401  (the spec below is plain TOML)

    spec = grid_spec()
    lines = ['[sweep]', 'name = "huge"', 'kind = "frequency"', '[grid]', 'mesh_hz = [300.0]']
    lines += [f'"{k}" = [{", ".join(repr(v) for v in vs)}]' for k, vs in spec["grid"].items() if k != "mesh_hz"]
    lines += ['[fixed]', 'concept = "c3"']
    path = tmp_path / "huge.toml"
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    r = cli("sweep", str(path), "--out", str(out), "--workers", "2")
    msg = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(msg) == 1, r.stderr[-1000:]
    assert "1.02e+13 cases on 2 worker(s)" in msg[0] and "--allow-large" in msg[0], msg[0]
    assert not out.exists()


# ---------------------------------------------------------------------- the library
def test_library_fxlms_taps_1e9_refused_and_allowed(monkeypatch):
    p = avc.Plant.from_modal([2 * np.pi * 100.0], 0.02, [[1.0], [0.5]], [[1.0]], fs_hz=10_000.0,
                             disturbance_inputs=[0])
    d = np.cos(0.06 * np.arange(10_000))
    exc = refused_quickly(lambda: avc.fxlms(p, disturbance=d, frequencies_hz=[100.0], taps=10 ** 9, weight_every=1))
    assert str(exc).startswith("taps=1000000000 (10000 samples): about ")
    est = exc.estimate
    # memory: the weight history alone is samples x taps x 8 B (weight_every=1)
    assert est.bytes >= 10_000 * 1e9 * 8.0 and est.bytes == pytest.approx(
        10_000 * wl.LOOP_BYTES_PER_SAMPLE + wl.LOOP_BYTES_PER_WEIGHT_PATH * 1e9 + wl.LOOP_BYTES_PER_LINE_TAIL
        * 0.2 * 10_000 + 10_000 * 1e9 * 8.0, rel=1e-12)
    assert est.seconds == pytest.approx(10_000 * (wl.LOOP_S_PER_SAMPLE + wl.LOOP_S_PER_BLOCK_CHANNEL * 1 * 3
                                                  + wl.LOOP_S_PER_WEIGHT_PATH * 1e9) + wl.LOOP_S_PER_RUN, rel=1e-12)
    monkeypatch.setattr("avc.api.array_drive", sentinel)
    with pytest.raises(Reached):
        avc.fxlms(p, disturbance=d, frequencies_hz=[100.0], taps=10 ** 9, allow_large=True)


def test_library_fxlms_of_moderate_size_runs():
    p = avc.Plant.from_modal([2 * np.pi * 100.0], 0.02, [[1.0], [0.5]], [[1.0]], fs_hz=10_000.0,
                             disturbance_inputs=[0])
    d = np.cos(2 * np.pi * 80.0 * np.arange(20_000) / 10_000.0)
    run = avc.fxlms(p, disturbance=d, frequencies_hz=[80.0], taps=256, form="fir")
    assert run.weights.shape == (1, 256) and run.attenuation_db[0] > 20


def test_library_noise_sweep_seeds_1e9(scn, warm, monkeypatch):
    exc = refused_quickly(lambda: avc.noise_sweep(scn, "c4", seeds=10 ** 9))
    n = 2.0 * scn.time.fs_hz                           # 2 s at fs
    runs = 2 * 5 * 1e9                                 # reference and sensor rows x 5 SNRs x seeds
    assert f"({runs:.3g} runs of {int(n)} samples)" in str(exc)
    from avc.engine.rotor import rotor_loop

    pl = rotor_loop(scn, "c4", 300.0, 2.0, None).plant
    per_sample = wl.LOOP_S_PER_SAMPLE + wl.LOOP_S_PER_BLOCK_CHANNEL * pl.n_blocks * 3 + wl.LOOP_S_PER_WEIGHT_PATH * 2
    assert exc.estimate.seconds == pytest.approx(runs * (n * per_sample + wl.LOOP_S_PER_RUN), rel=1e-12)
    monkeypatch.setattr("avc.studies.fxlms.fxlms_case", sentinel)
    with pytest.raises(Reached):
        avc.noise_sweep(scn, "c4", seeds=10 ** 9, allow_large=True)


def test_library_default_noise_sweep_is_within_the_limits(scn, warm):
    from avc.engine.rotor import rotor_loop
    from avc.studies.fxlms import rotor_run_work

    est = rotor_run_work(rotor_loop(scn, "c4", 300.0, 2.0, None), "narrowband", 1, 32, 2 * 5 * 8, False, ())
    assert not est.too_large and est.seconds > 80 * wl.LOOP_S_PER_RUN


def test_harmonics_1e9_refused_before_any_work(scn, warm, cli):
    """10^9 harmonics of a 300 Hz mesh lie far above fs/2: the line check refuses them (with or without
    allow_large, which cannot make a line above Nyquist mean something) before the work estimate, fast,
    in one line naming the parameter (the flag on the command line)."""
    import tracemalloc

    from avc.errors import InputError
    from avc.studies.fxlms import fxlms_case

    for allow in (False, True):
        tracemalloc.start()
        t = time.perf_counter()
        try:
            with pytest.raises(InputError) as ei:
                fxlms_case(scn, "c4", harmonics=10 ** 9, allow_large=allow)
        finally:
            wall, peak = time.perf_counter() - t, tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
        assert wall < REFUSAL_S and peak < SMALL_PEAK_BYTES
        assert ei.value.parameter == "harmonics" and "fs/2 = 10000 Hz" in str(ei.value)
    r = cli("fxlms", "--concept", "c4", "--harmonics", "1000000000")
    # (the command line holds --harmonics to its range, 1..64, before the library sees it)
    assert r.returncode == 2 and r.stderr.startswith("avc fxlms: error: --harmonics: 1000000000 is out of range")


def test_library_absorber_t_end_100_s(monkeypatch):
    from avc.scenario import load_absorber_scenario
    from avc.studies import absorber as ab
    from plant import absorber as A

    scn = load_absorber_scenario()
    # (1e9 s lies outside the case's range, [0.001, 100] s, refused before any estimate; 100 s is the
    # longest run the range allows, and its estimate is above the limit)
    exc = refused_quickly(lambda: ab.simulate_case(scn, "fig5", t_end_s=100.0))
    # the closed-form count: every run's ceil(t / h / 100) x 100 steps
    npp = scn.get("time", "n_per_period")
    steps = sum(math.ceil(100.0 / A.step_size(r["params"], npp, "eq2")[0] / 100) * 100
                for r in ab._runs(scn, "fig5", "eq2"))
    assert exc.estimate.seconds == pytest.approx(steps * wl.ABSORBER_S_PER_STEP, rel=1e-12)
    assert f"({steps:.3g} RK4 steps)" in str(exc)
    # the default fig5 run (the longest case, ~1.2e8 steps) is accepted
    steps8 = sum(math.ceil(8.0 / A.step_size(r["params"], npp, "eq2")[0] / 100) * 100
                 for r in ab._runs(scn, "fig5", "eq2"))
    assert not wl.absorber_steps(steps8).too_large
    monkeypatch.setattr(A, "simulate", sentinel)
    with pytest.raises(Reached):
        ab.simulate_case(scn, "fig5", t_end_s=100.0, allow_large=True)


def test_library_concept_study_points(scn, monkeypatch):
    exc = refused_quickly(lambda: avc.concept_study(scn, points=200_002))
    assert exc.estimate.bytes == 200_002 * wl.FREQUENCY_BYTES_PER_POINT > wl.LIMIT_BYTES
    assert exc.estimate.seconds == pytest.approx(200_002 * wl.FREQUENCY_S_PER_POINT, rel=1e-12)
    assert "1 GiB of memory" in str(exc) and "run time" not in str(exc)       # only the limit exceeded
    study = avc.concept_study(scn, points=2001)                                # moderate: accepted
    assert len(study.f_hz) == 2001
    monkeypatch.setattr("avc.studies.frequency.study_on_grid", sentinel)
    with pytest.raises(Reached):
        avc.concept_study(scn, points=200_002, allow_large=True)


def test_library_sweep_of_1e13_cases(tmp_path, monkeypatch):
    from avc.sweep.spec import SweepSpec, load_spec

    spec = load_spec(grid_spec())
    assert spec.n_cases == 400 ** 5
    exc = refused_quickly(lambda: avc.sweep(spec, tmp_path / "o", workers=4))
    assert exc.estimate.seconds == pytest.approx(400 ** 5 * wl.SWEEP_S_FREQUENCY_CASE / 4, rel=1e-12)
    assert exc.estimate.bytes == pytest.approx(400 ** 5 * wl.SWEEP_BYTES_PER_CASE, rel=1e-12)
    assert str(exc).startswith("grid=1 x 400 x 400 x 400 x 400 x 400 values (1.02e+13 cases on 4 worker(s))")
    assert not (tmp_path / "o").exists()
    monkeypatch.setattr(SweepSpec, "cases", sentinel)
    with pytest.raises(Reached):
        avc.sweep(spec, tmp_path / "o", workers=4, allow_large=True)


def test_fxlms_sweep_case_cost_follows_duration_and_fs():
    from avc.sweep.run import sweep_work
    from avc.sweep.spec import load_spec

    spec = load_spec({"sweep": {"name": "t", "kind": "fxlms"}, "grid": {"duration_s": [1.0, 3.0],
                      "mesh_hz": [200.0, 300.0, 400.0]}, "fixed": {"concept": "c4"}})
    est = sweep_work(spec, 3)
    n = 2.0 * avc.load_scenario().time.fs_hz          # the mean duration (2 s) at fs
    per_case = n * (wl.LOOP_S_PER_SAMPLE + wl.LOOP_S_PER_BLOCK_CHANNEL * wl.ROTOR_BLOCKS * 3
                    + wl.LOOP_S_PER_WEIGHT_PATH * 2) + wl.LOOP_S_PER_RUN
    assert est.seconds == pytest.approx(6 * per_case / 3, rel=1e-12) and not est.too_large


def test_allow_large_must_be_a_bool():
    with pytest.raises(avc.InputTypeError):
        wl.check(wl.frequency_points(10), allow_large="yes")


def test_formats():
    assert [wl.format_seconds(s) for s in (0.5, 42, 600, 3 * 3600 + 600, 5 * 86400)] == \
        ["0.5 s", "42 s", "10 min", "3.2 h", "5 days"]
    assert [wl.format_bytes(b) for b in (512, 1.5 * 2 ** 20, 40 * 2 ** 30)] == ["512 B", "1.5 MiB", "40 GiB"]
    e = wl.WorkEstimate(3 * 3600.0, 40 * 2 ** 30, (("taps", 10),), "5 samples")
    assert e.message({"taps": "--taps"}, allow="--allow-large") == (
        "--taps 10 (5 samples): about 3 h and 40 GiB, above the limits of 10 min of run time and 1 GiB of "
        "memory; pass --allow-large to run it anyway")
