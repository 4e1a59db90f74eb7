"""The library's lean run (issue 9: a run through avc.fxlms costs little more than the loop): the
reference pass deferred to the first figure asked for, the divergence guard from an l1 bound of the
disturbance path, and the values derived from an immutable plant kept on it.

Each deferred or kept value is checked against the value computed at once: bit for bit."""
import dataclasses

import control
import numpy as np
import pytest

import avc
from avc.engine.arrays import loop_arrays
from avc.engine.drive import array_drive
from avc.engine.kernel import loop_kernel
from avc.engine.loop import disturbance_l1, run_closed_loop
from controllers.fxlms import FxLMSConfig, SecondaryPathModel

FS = 20_000.0
F0 = 230.0


def _plant(z=0.04, f=(120.0, 410.0)):
    w1, w2 = 2 * np.pi * f[0], 2 * np.pi * f[1]
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag([w1 ** 2, w2 ** 2]), -np.diag([2 * z * w1, 2 * z * w2])]])
    sys = control.ss(A, [[0, 0], [0, 0], [1.0, 0.3], [0.4, 1.0]], [[1e3, -7e2, 0, 0]], [[0, 0]])
    return avc.Plant.from_statespace(sys, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])


def _brute_l1(plant, n):
    """sum_n>=1 |h(n)| of the disturbance -> error impulse response, summed over n samples."""
    h = plant.impulse_response(n, plant.disturbance_inputs[0], plant.error_outputs[0])
    return float(np.sum(np.abs(h[1:])))


@pytest.mark.parametrize("case", ["two modes", "light damping", "critically damped (Jordan)"])
def test_l1_bound_is_an_upper_bound_and_not_loose(case):
    """disturbance_l1 >= the l1 norm of the impulse response summed until its tail is below 1e-12 of it,
    and within 4 x of it (the residue bound: exact for a real pole, |h| envelope for a complex pair)."""
    if case == "two modes":
        p = _plant()
    elif case == "light damping":
        p = _plant(z=0.002)
    else:   # one critically damped mode: a repeated real discrete pole in one 2x2 block
        # (a state space with that pole is refused as defective; modal data with zeta = 1 is allowed)
        p = avc.Plant.from_modal([2 * np.pi * 150.0], [1.0], [[1.0], [1.0]], [[1e3]], fs_hz=FS,
                                 disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    n = 400_000 if case == "light damping" else 60_000
    brute = _brute_l1(p, n)
    bound = float(disturbance_l1(loop_arrays(p))[0, 0])
    assert bound >= brute * (1 - 1e-12)
    assert bound <= 4.0 * brute


def test_l1_of_the_rotor_ignores_its_unseen_rigid_mode():
    """The rotor's rigid-body block has |lambda| = 1 but the housing does not see it: the bound stays
    finite, and bounds the TE -> housing acceleration response summed over 2 s."""
    p = avc.rotor_plant(avc.load_scenario(), "c4")
    bound = float(disturbance_l1(loop_arrays(p))[0, 0])
    assert np.isfinite(bound)
    assert bound >= _brute_l1(p, 40_000) * (1 - 1e-12)


def test_lean_run_equals_the_eager_run():
    """avc.fxlms defers the reference pass: its result, once asked for, equals run_closed_loop's run at
    once on the same drive, field by field (records bit for bit; the guard band differs but is not hit)."""
    p = _plant()
    d = np.cos(2 * np.pi * F0 * np.arange(20_000) / FS)
    run = avc.fxlms(p, disturbance=d, form="narrowband", frequencies_hz=[F0], weight_every=1)
    drv = array_drive(FS, d, None, 1, base_hz=F0)
    cfg = FxLMSConfig(form="narrowband", harmonics=(1.0,), model=SecondaryPathModel(kind="exact", seed=1))
    eager = run_closed_loop(p, drv, cfg, full_records=True, weight_history=1)
    lazy = run.result
    assert np.array_equal(run.error, eager.e_dec) and np.array_equal(run.command, eager.f_dec)
    assert np.array_equal(run.weight_history, eager.weight_history)
    assert lazy.attenuation_db == eager.attenuation_db and lazy.verdict == eager.verdict
    assert np.array_equal(lazy.tail_e_uncontrolled, eager.tail_e_uncontrolled)
    assert run.attenuation_db[0] > 60.0
    assert run.result is lazy          # assembled once


def test_lean_run_still_stops_a_diverging_loop():
    """With the guard from the l1 bound, a step size 3 x the bound (check_stability off) is still
    stopped and reported diverged, before the end of the run."""
    p = _plant()
    d = np.cos(2 * np.pi * F0 * np.arange(40_000) / FS)
    ok = avc.fxlms(p, disturbance=d, form="narrowband", frequencies_hz=[F0])
    run = avc.fxlms(p, disturbance=d, form="narrowband", frequencies_hz=[F0], mu=3.0 * ok.mu_max,
                    check_stability=False)
    assert run.diverged and len(run.error) < 40_000
    assert run.attenuation_db == [None]


def test_plant_is_immutable_and_its_memo_per_object():
    """A Plant's arrays are read-only (a kept value cannot go stale); dataclasses.replace starts a new
    memo; the kept bound is the one computed at once."""
    from avc.engine.bounds import compute_stability_bound, stability_bound

    p = _plant()
    with pytest.raises(ValueError):
        p.a[0, 0] = 0.0
    arr = loop_arrays(p)
    assert loop_arrays(p) is arr and loop_arrays(dataclasses.replace(p)) is not arr
    cfg = FxLMSConfig(form="narrowband", harmonics=(1.0,))
    b1 = stability_bound(p, arr, cfg, F0)
    assert stability_bound(p, arr, cfg, F0) is b1
    assert b1 == compute_stability_bound(p, arr, cfg, F0)
    b2 = stability_bound(p, arr, dataclasses.replace(cfg, mu_fraction=0.1), F0)
    assert b2.mu_max == b1.mu_max and b2.mu_default == pytest.approx(b1.mu_default / 3, rel=1e-12)


def test_the_loop_is_compiled_for_writeable_arrays_only():
    """The plant's read-only arrays never reach the fused loop (numba would compile it a second time,
    for read-only array types): after rotor and user-plant runs every signature is of writeable arrays."""
    avc.fxlms(_plant(), disturbance=np.cos(np.arange(4000) * 0.07), form="narrowband", frequencies_hz=[F0])
    from avc.studies.fxlms import fxlms_case

    fxlms_case(avc.load_scenario(), "c4", 300.0, duration_s=0.1)
    assert loop_kernel.signatures
    assert not any("readonly" in str(s) for s in loop_kernel.signatures)


def test_rotor_set_up_kept_per_parameters():
    """The rotor's modal plant, discretisation and loop Plant are made once per set-up (a study runs one
    concept at many mesh frequencies): the same parameters give the same read-only objects, a changed
    parameter a new plant whose modes differ; the kept set-up equals a freshly built one bit for bit."""
    import avc.engine.rotor as rotor_mod
    from plant.discrete import discretize
    from plant.rotor import modal_plant

    scn = avc.load_scenario()
    a = rotor_mod.rotor_loop(scn, "c4", 300.0, 0.01)
    b = rotor_mod.rotor_loop(scn, "c4", 500.0, 0.02)
    assert a.plant is b.plant and a.discrete is b.discrete and a.modal is b.modal
    assert not a.discrete.a11.flags.writeable and not a.modal.omega_rad_s.flags.writeable
    stiff = avc.load_scenario(overrides=["rotor.bearing_k_n_per_m=2e8"])
    c = rotor_mod.rotor_loop(stiff, "c4", 300.0, 0.01)
    assert c.plant is not a.plant and not np.array_equal(c.plant.block_f_hz, a.plant.block_f_hz)
    fresh = discretize(modal_plant(scn.rotor, ("c4",), scn.study.variant), scn.time.fs_hz)
    A, B, C, D = fresh.state_space_matrices("acc")
    A2, B2, C2, D2 = a.discrete.state_space_matrices("acc")
    assert np.array_equal(A, A2) and np.array_equal(B, B2) and np.array_equal(C, C2)
