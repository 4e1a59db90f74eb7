"""The fused loop (avc/engine/kernel.py) against its plain-Python twin (avc/reference.py), and
the plant step against independent references (scipy dlsim, the continuous FRF, the noise theory's
direct sum), on small random cases: every form, model, identification mode, normalisation, both
clamps, per-sample model gains, exact tones (fixed and on a run-up grid), several actuators/sensors."""
import dataclasses
import math

import numpy as np
import pytest
from scipy.signal import dlsim

from avc.engine.arrays import Tone, loop_arrays
from avc.engine.kernel import (FORM_FIR, FORM_NB, FORM_OFF, LoopModel, LoopRecords, LoopSettings, LoopSignals,
                               loop_kernel)
from avc.reference import loop_reference
from plant.discrete import discretize, synthetic_plant
from plant.loop import Plant

FS = 20_000.0


def _plant(J=1, K=1, seed=0, n_modes=5):
    """A random modal plant: inputs (d, u_1..u_J), outputs (e_1..e_K acc, x_1..x_J disp)."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.sort(rng.uniform(200.0, 3000.0, n_modes))
    phi_in = rng.standard_normal((1 + J, n_modes))
    phi_e = rng.standard_normal((K, n_modes))
    phi_x = rng.standard_normal((J, n_modes))
    pe = Plant.from_modal(w, 0.03, phi_in, np.vstack([phi_e, phi_x]), FS, output="acc")
    px = Plant.from_modal(w, 0.03, phi_in, np.vstack([phi_e, phi_x]), FS, output="disp")
    c = np.concatenate([pe.c[:K], px.c[K:]])
    d = np.concatenate([pe.d[:K], px.d[K:]])
    d[:K] += 0.01 * rng.standard_normal((K, 1 + J))          # some direct feedthrough of every input
    d[K:] += 1e-9 * rng.standard_normal((J, 1 + J))
    return Plant(fs_hz=FS, a=pe.a, b=pe.b, c=c, d=d, input_names=tuple(f"u{i}" for i in range(1 + J)),
                 output_names=tuple(f"y{i}" for i in range(K + J)), disturbance_inputs=(0,),
                 actuator_inputs=tuple(range(1, 1 + J)), error_outputs=tuple(range(K)), ac=pe.ac, bc=pe.bc)


def _case(form, J=1, K=1, shat_fir=False, id_mode=0, norm=False, per_sample=False, tones=0, grid=False,
          clamps=False, seed=0, n=260, modes=5, held=True, x_both=False, guard=None, rotate=False, rhat=False,
          modified=False):
    rng = np.random.default_rng(seed)
    pl = _plant(J, K, seed, modes)
    nh, M, L = 2, 6, 5
    base = 300.0 if not grid else np.linspace(300.0, 420.0, n)
    tl = [Tone(0, float(h + 1), complex(rng.standard_normal(), rng.standard_normal())) for h in range(tones)]
    arr = loop_arrays(pl, displacement_outputs=list(range(K, K + J)), tones=tl, base_hz=base)
    if not held:     # the disturbance enters only as the exact tones (the rotor's TE): no held input
        arr = arr._replace(bd=np.zeros_like(arr.bd))
    if x_both:       # an actuator row reading both block coordinates (a velocity-like x)
        arr = arr._replace(cx=arr.cx + 0.1 * rng.standard_normal(arr.cx.shape))
    phase = np.cumsum(2 * np.pi * np.broadcast_to(base, (n,)) / FS)
    S = LoopSignals(d=rng.standard_normal((n, 1)), phase=phase, harm=np.array([1.0, 2.0]), xref=np.zeros(0),
                    m1=0.1 * rng.standard_normal((1 if form == FORM_FIR else 2 * nh, n)),
                    m2=0.5 * rng.standard_normal((n, K)),
                    v=0.3 * rng.standard_normal((n, J)) if id_mode else np.zeros((0, J)))
    if rhat:         # the filtered reference given before the loop (the FIR form's exact model)
        S = S._replace(rhat=rng.standard_normal((K, J, n)))
    ng = n if per_sample else 1
    Mo = LoopModel(g_re=rng.standard_normal((K, J, nh, ng)), g_im=rng.standard_normal((K, J, nh, ng)),
                   shat=0.1 * rng.standard_normal((K, J, M)),
                   w0=0.01 * rng.standard_normal((J, L if form == FORM_FIR else 2 * nh)))
    mu = (0.05 if norm else 1e-3) * (30.0 if clamps else 1.0)
    St = LoopSettings(form=form, taps=L if form == FORM_FIR else 1, normalized=norm, shat_fir=shat_fir,
                      id_mode=id_mode, n_on=60, n_tail=200, dec=7, lc_block=11, w_dec=13, delay=2, mu=mu,
                      leak=1.0 - mu * np.linspace(0.01, 0.03, J), eps=1e-3, mu_id=0.05, mu_online=0.02,
                      f_sat=np.full(J, math.inf), e_lim=1e12, u_lim=1e12, v_lim=False, kp=np.zeros(J),
                      s_lo=np.full(J, -math.inf), s_hi=np.full(J, math.inf))
    if modified:   # the modified FxLMS's error (narrowband on the FIR models)
        St = St._replace(modified=True)
    if rotate:   # the tones' phasors rotated between resyncs (records.PHASOR_RESYNC = 256 < n)
        St = St._replace(phase_step=2 * np.pi * 300.0 / FS)
    if guard is not None:   # the causal limits, tight enough to end the run (or a NaN sample that does)
        St = St._replace(g_l1=np.full((K, 1), 0.5), e_scale=guard, e_lim=0.0, u_scale=1e3, u_lim=1e-3)
        if guard == 0.0:
            S.d[150, 0] = math.nan
            St = St._replace(e_scale=1e6)
    if clamps:   # a force clamp and a stroke window well inside the free motion: both must bite
        free = loop_kernel(arr, S, Mo, St)
        s = 0.3 * float(np.max(np.abs(free.actuator_displacement)))
        St = St._replace(f_sat=0.3 * np.max(np.abs(free.force), axis=0), v_lim=True,
                         kp=np.where(np.arange(J) == 0, 2e3, 0.0), s_lo=np.full(J, -s), s_hi=np.full(J, 0.5 * s))
        # (with several actuators only the first is a stack: the others meet the force clamp)
    return arr, S, Mo, St


def _same(fast, slow):
    assert type(fast) is type(slow) is LoopRecords
    for name in LoopRecords._fields:
        a, b = np.asarray(getattr(fast, name), dtype=float), np.asarray(getattr(slow, name), dtype=float)
        assert a.shape == b.shape, name
        assert np.max(np.abs(a - b), initial=0.0) <= 1e-12 * max(1.0, np.max(np.abs(b), initial=0.0)), name


CASES = {
    "fir": dict(form=FORM_FIR, shat_fir=True),
    "fir-norm-online": dict(form=FORM_FIR, shat_fir=True, id_mode=2, norm=True),
    "nb": dict(form=FORM_NB),
    "nb-norm": dict(form=FORM_NB, norm=True),
    "nb-fir-model-offline": dict(form=FORM_NB, shat_fir=True, id_mode=1),
    "nb-fir-model-online-norm": dict(form=FORM_NB, shat_fir=True, id_mode=2, norm=True),
    "nb-per-sample-model": dict(form=FORM_NB, per_sample=True),
    "open-loop": dict(form=FORM_OFF),
    "nb-two-tones": dict(form=FORM_NB, tones=2),
    "fir-tones-on-a-run-up-grid": dict(form=FORM_FIR, shat_fir=True, tones=2, grid=True),
    "nb-clamps": dict(form=FORM_NB, clamps=True),
    "fir-clamps": dict(form=FORM_FIR, shat_fir=True, clamps=True),
    # the one-pass loops run over zero blocks up to a multiple of 8 from 16 blocks on: block counts below,
    # at and above that, the one tone folded into the pass (no held input), x reading both coordinates,
    # two actuators
    "nb-one-tone-in-the-pass-9-modes": dict(form=FORM_NB, tones=1, held=False, modes=9),
    "fir-one-tone-in-the-pass-16-modes": dict(form=FORM_FIR, shat_fir=True, tones=1, held=False, modes=16),
    "nb-one-tone-in-the-pass-x-both-7-modes": dict(form=FORM_NB, tones=1, held=False, x_both=True, modes=7),
    "nb-x-both-1-mode": dict(form=FORM_NB, x_both=True, modes=1),
    "nb-J2-K1-one-tone-17-modes": dict(form=FORM_NB, J=2, K=1, tones=1, held=False, modes=17),
    # the tones' cos/sin rotated at a constant speed (LoopSettings.phase_step), through a resync at n = 256:
    # the reference harmonics of the tones' orders share them (NB, FIR), with reference noise, J = 2
    "nb-two-tones-rotated": dict(form=FORM_NB, tones=2, rotate=True),
    "fir-one-tone-in-the-pass-rotated-16-modes": dict(form=FORM_FIR, shat_fir=True, tones=1, held=False, modes=16,
                                                      rotate=True),
    "nb-J2-K1-one-tone-rotated-17-modes": dict(form=FORM_NB, J=2, K=1, tones=1, held=False, modes=17, rotate=True),
    # the causal divergence limits (LoopSettings.g_l1): biting, and a NaN disturbance sample
    "nb-causal-guard-ends-the-run": dict(form=FORM_NB, guard=10.0),
    "fir-causal-guard-nan-sample": dict(form=FORM_FIR, shat_fir=True, guard=0.0, J=2, K=2),
    "multichannel-nb-J2-K2": dict(form=FORM_NB, J=2, K=2, tones=1),
    # the FIR form reading a filtered reference made before the loop (LoopSignals.rhat), SISO and J x K
    "fir-given-filtered-reference": dict(form=FORM_FIR, shat_fir=True, rhat=True),
    "multichannel-fir-J2-K3-given-filtered-reference-norm": dict(form=FORM_FIR, J=2, K=3, shat_fir=True, rhat=True,
                                                                 norm=True),
    "multichannel-fir-J3-K2-online": dict(form=FORM_FIR, J=3, K=2, shat_fir=True, id_mode=2),
    "multichannel-nb-J2-K1-clamps": dict(form=FORM_NB, J=2, K=1, clamps=True),
    "multichannel-nb-J3-K1-per-sample-model-norm": dict(form=FORM_NB, J=3, K=1, per_sample=True, norm=True),
    # the modified FxLMS (LoopSettings.modified): SISO, normalised with the clamps, with a probe on the commands
    # (identified offline), and J x K with an exact tone
    "nb-modified": dict(form=FORM_NB, shat_fir=True, modified=True),
    "nb-modified-norm-clamps": dict(form=FORM_NB, shat_fir=True, modified=True, norm=True, clamps=True),
    "nb-modified-probe-offline": dict(form=FORM_NB, shat_fir=True, modified=True, id_mode=1),
    "multichannel-nb-J2-K2-modified": dict(form=FORM_NB, J=2, K=2, tones=1, shat_fir=True, modified=True),
    "multichannel-nb-J2-K3-modified-online-norm": dict(form=FORM_NB, J=2, K=3, shat_fir=True, modified=True,
                                                       id_mode=2, norm=True),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_kernel_equals_python_reference(name):
    args = _case(**CASES[name])
    fast = loop_kernel(*args)
    slow = loop_reference(*args)
    _same(fast, slow)
    if CASES[name].get("guard") is not None:   # it ended the run, at the NaN sample where there is one
        assert fast.diverged and (fast.n_done == 150 if CASES[name]["guard"] == 0.0 else 0 < fast.n_done < 260)
    if CASES[name].get("clamps"):
        assert fast.n_saturated[0] > 0 and fast.n_saturated[1] > 0   # both limits bit (force, voltage)


def test_rotated_tone_phasors_equal_the_library_cos_sin():
    """At a constant speed the loop rotates the tones' (cos, sin) by the phase step between resyncs every
    PHASOR_RESYNC samples: against math.cos/sin of every sample (phase_step = 0) over 20000 samples of a
    phase ramp (phi(n) = n dphi, as the mesh drive makes it) the records agree to 1e-11 of their peak (measured
    9e-13: the rotation's round-off, ~eps a step over 256 steps at most, through the plant's gain), and the
    final weights too."""
    n = 20_000
    arr, S, Mo, St = _case(FORM_NB, tones=2, n=n, modes=9)
    S = S._replace(phase=2 * np.pi * 300.0 * np.arange(n) / FS, m1=np.zeros((4, 0)), m2=np.zeros((0, 1)))
    St = St._replace(n_tail=n - 500, mu=1e-4, leak=np.ones(1))   # (a step at which the whole run stays bounded)
    exact = loop_kernel(arr, S, Mo, St)
    rot = loop_kernel(arr, S, Mo, St._replace(phase_step=2 * np.pi * 300.0 / FS))
    assert exact.n_done == rot.n_done == n and not exact.diverged and not rot.diverged
    for name in ("error", "force", "actuator_displacement", "tail_error", "tail_physical_error", "weights"):
        a, b = np.asarray(getattr(rot, name)), np.asarray(getattr(exact, name))
        assert np.max(np.abs(a - b)) <= 1e-11 * np.max(np.abs(b)), name
    assert not np.array_equal(rot.error, exact.error)       # (the rotation did run)


def test_drive_phase_step_only_for_a_ramp():
    """Drive.phase_step: the step of a constant-speed mesh drive (2 pi f_mesh / fs), 0 for a run-up and
    for a phase that is not a ramp to round-off (a user's reference phase with a 1e-9 rad jitter)."""
    from avc.engine.drive import mesh_drive
    from plant.excitation import mesh_excitation

    d = mesh_drive(mesh_excitation(FS, 0.5, mesh_hz=300.0, teeth=20, te_amp_m=[1e-6]))
    assert d.phase_step() == pytest.approx(2 * np.pi * 300.0 / FS, rel=1e-14)
    run_up = mesh_drive(mesh_excitation(FS, 0.5, mesh_hz=(250.0, 350.0), teeth=20, te_amp_m=[1e-6]))
    assert run_up.phase_step() == 0.0
    jit = dataclasses.replace(d, phase_rad=d.phase_rad + 1e-9 * np.sin(np.arange(d.n_samples)))
    assert jit.constant_speed and jit.phase_step() == 0.0


def test_open_loop_equals_scipy_dlsim():
    """The plant step of the loop (no controller, held disturbance) equals scipy's dlsim of the
    block-diagonal state space, errors and displacements, to 1e-9."""
    pl = _plant(J=1, K=1, seed=5)
    arr = loop_arrays(pl, displacement_outputs=[1])
    rng = np.random.default_rng(5)
    n = 400
    d = rng.standard_normal((n, 1))
    S = LoopSignals(d=d, phase=np.zeros(n), harm=np.ones(1), xref=np.zeros(0), m1=np.zeros((1, 0)),
                    m2=np.zeros((0, 1)), v=np.zeros((0, 1)))
    Mo = LoopModel(g_re=np.zeros((1, 1, 1, 1)), g_im=np.zeros((1, 1, 1, 1)), shat=np.zeros((1, 1, 1)),
                   w0=np.zeros((1, 1)))
    St = LoopSettings(form=FORM_OFF, taps=1, normalized=False, shat_fir=False, id_mode=0, n_on=n, n_tail=0,
                      dec=1, lc_block=10, w_dec=0, delay=1, mu=0.0, leak=np.ones(1), eps=1.0, mu_id=0.0,
                      mu_online=0.0, f_sat=np.full(1, math.inf), e_lim=math.inf, u_lim=math.inf, v_lim=False,
                      kp=np.zeros(1), s_lo=np.full(1, -math.inf), s_hi=np.full(1, math.inf))
    out = loop_kernel(arr, S, Mo, St)
    nb = pl.n_blocks
    A = np.zeros((2 * nb, 2 * nb))
    for i in range(nb):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = pl.a[:, i].reshape(2, 2)
    B = np.array([[pl.b[0, r, i]] for i in range(nb) for r in range(2)])
    C = np.array([[pl.c[o, r, i] for i in range(nb) for r in range(2)] for o in range(2)])
    _, y, _ = dlsim((A, B, C, pl.d[:, [0]], 1 / FS), d[:, 0])
    assert np.max(np.abs(out.error[:n, 0] - y[:, 0])) < 1e-9 * np.max(np.abs(y[:, 0]))
    assert np.max(np.abs(out.actuator_displacement[:n, 0] - y[:, 1])) < 1e-9 * np.max(np.abs(y[:, 1]))


def test_exact_tone_reproduces_the_continuous_response():
    """Open loop, constant speed, the disturbance entered as an exact tone: the steady error at the line
    equals the continuous FRF to 1e-9 (the ZOH-held tone differs by > 1e-4 at 800 Hz)."""
    from avc.engine.drive import mesh_drive
    from plant.excitation import mesh_excitation

    mp = synthetic_plant(n_modes=5, f_max_hz=3000.0, seed=0)
    dp = discretize(mp, FS)
    pl = Plant.from_discrete_modal(dp, outputs=[("housing", "acc")])
    fm = 800.0
    exc = mesh_excitation(FS, 3.0, mesh_hz=fm)
    dr = mesh_drive(exc)
    arr = loop_arrays(pl, tones=dr.tones, base_hz=fm)
    N = exc.n_samples
    n_tail = N - int(FS)
    S = LoopSignals(d=dr.d, phase=dr.phase_rad, harm=np.ones(1), xref=np.zeros(0), m1=np.zeros((1, 0)),
                    m2=np.zeros((0, 1)), v=np.zeros((0, 1)))
    Mo = LoopModel(g_re=np.zeros((1, 1, 1, 1)), g_im=np.zeros((1, 1, 1, 1)), shat=np.zeros((1, 1, 1)),
                   w0=np.zeros((1, 1)))
    St = LoopSettings(form=FORM_OFF, taps=1, normalized=False, shat_fir=False, id_mode=0, n_on=N, n_tail=n_tail,
                      dec=100, lc_block=100, w_dec=0, delay=1, mu=0.0, leak=np.ones(1), eps=1.0, mu_id=0.0,
                      mu_online=0.0, f_sat=np.full(1, math.inf), e_lim=math.inf, u_lim=math.inf, v_lim=False,
                      kp=np.zeros(1), s_lo=np.full(1, -math.inf), s_hi=np.full(1, math.inf))
    out = loop_kernel(arr, S, Mo, St)
    Y = 2 * np.mean(out.tail_physical_error[:, 0] * np.exp(-1j * dr.phase_rad[n_tail:]))
    w = 2 * np.pi * fm
    cont = -w * w * mp.receptance([fm])[0, 0, 0] * 10e-6
    assert abs(Y / cont - 1) < 1e-9
    zoh = pl.frequency_response([fm])[0, 0, 0] * 10e-6
    assert abs(zoh / cont - 1) > 1e-4


def test_line_noise_closed_form_equals_the_direct_sum():
    """The eigen closed form of the loop's line noise (avc.engine.noise) equals an independent
    evaluation: the covariance by the doubling algorithm P = sum A^k b b^T A^kT and the windowed sum of
    R(m) = c A^m P c term by term, to 1e-6, on the rotor (c4 and the stiff c1_torque loop at 150 Hz,
    where scipy's Lyapunov solve had been 1.3 dB off)."""
    from avc.engine.noise import line_noise_power
    from avc.engine.paths import notch_loop_matrix, notch_output_rows, secondary_path
    from avc.engine.rotor import rotor_loop
    from avc.scenario import load_scenario

    scn = load_scenario()
    for concept, f in (("c4", 300.0), ("c1_torque", 150.0)):
        rl = rotor_loop(scn, concept, f, 0.1)
        arr = loop_arrays(rl.plant, rl.displacement_outputs)
        om = np.array([2 * np.pi * f / FS])
        s = secondary_path(rl.plant, [f], 1)[:, 0, 0]
        from avc.engine.bounds import stability_bound
        from controllers.fxlms import FxLMSConfig

        mu = stability_bound(rl.plant, arr, FxLMSConfig(), f, 1, shat_gains=s).mu_default
        N = 3000
        for inject in ("sensor", "command"):
            fast = line_noise_power(arr, om, s, mu, 1, N, inject)
            A = notch_loop_matrix(arr, om, s, mu, 1)
            cy, bs, bc = notch_output_rows(arr, 1, 1)
            b = bs if inject == "sensor" else bc
            P, Ak = np.outer(b, b), A.copy()
            for _ in range(40):
                P, Ak = P + Ak @ P @ Ak.T, Ak @ Ak
            v = P @ cy
            acc = N * float(cy @ v)
            for m in range(1, N):
                v = A @ v
                acc += 2 * (N - m) * float(cy @ v) * math.cos(om[0] * m)
            assert fast == pytest.approx(4 * acc / N ** 2, rel=1e-6), (concept, inject)


def test_line_noise_powers_from_precomputed_modes_is_the_same_figure():
    """_floors takes one eigen-decomposition per noise input for all the lines (noise_modes): the powers
    from it equal, bit for bit, those line_noise_powers computes on its own, for each line of a
    two-line loop (c4 at 300 Hz, harmonics 1 and 2, mu the default of the bound) and both noise inputs."""
    from avc.engine.bounds import stability_bound
    from avc.engine.noise import line_noise_powers, noise_modes
    from avc.engine.paths import secondary_path
    from avc.engine.rotor import rotor_loop
    from avc.scenario import load_scenario
    from controllers.fxlms import FxLMSConfig

    rl = rotor_loop(load_scenario(), "c4", 300.0, 0.1)
    arr = loop_arrays(rl.plant, rl.displacement_outputs)
    f = np.array([300.0, 600.0])
    om = 2 * np.pi * f / FS
    s = secondary_path(rl.plant, f, 1)[:, 0, 0]
    mu = stability_bound(rl.plant, arr, FxLMSConfig(harmonics=(1, 2)), 300.0, 1, shat_gains=s).mu_default
    for inject in ("sensor", "command"):
        modes = noise_modes(arr, om, s, mu, 1, inject)
        for h in range(2):
            alone = line_noise_powers(arr, om, s, mu, 1, (200, 4000), inject, h)
            assert line_noise_powers(arr, om, s, mu, 1, (200, 4000), inject, h, modes=modes) == alone
            assert all(p > 0 for p in alone)
