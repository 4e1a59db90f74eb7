"""Plants that take over during a run (records.PlantSwitches): a mesh-frequency step and a drifting
stiffness. Kernel against its twin across switches; a switch to the same plant changes nothing; the
physical state is continuous across a stiffness change (energies on a 3-mass chain); the open-loop
response through a step against a fine continuous integration; the drift's staircase converges as its
segments refine; the rotor's re-convergence beside the narrowband theory."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lsim

import avc
from avc.engine.arrays import PlantChange
from avc.engine.drift import StiffnessDrift, modal_transfer, rotor_changes
from avc.engine.drive import mesh_drive
from avc.engine.kernel import loop_kernel
from avc.engine.loop import start_closed_loop
from avc.engine.records import PlantSwitches
from avc.reference import loop_reference
from controllers.fxlms import FxLMSConfig
from plant.discrete import discretize
from plant.excitation import mesh_excitation, stepped_excitation
from plant.loop import Plant
from plant.modal import ModalPlant, modal_solution

sys.path.insert(0, str(Path(__file__).parent))
from test_engine import CASES, _case, _same  # noqa: E402

FS = 20_000.0


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b), initial=0.0) / max(np.max(np.abs(b), initial=0.0), 1e-300))


def _random_switches(arr, n_at, seed, transfer=True) -> PlantSwitches:
    """Two switches on ``arr``'s plant: its arrays perturbed (A scaled by 0.98 so the blocks stay stable),
    with a random state map or none."""
    rng = np.random.default_rng(seed)
    S = len(n_at)
    nb = arr.a.shape[1]

    def pert(x, scale=0.1):
        return np.ascontiguousarray(np.stack([x * (1 + scale * rng.standard_normal(x.shape)) for _ in range(S)]))
    T = (np.ascontiguousarray(np.eye(2 * nb) + 0.2 * rng.standard_normal((S, 2 * nb, 2 * nb))) if transfer
         else np.zeros((S, 0, 0)))
    return PlantSwitches(at=np.asarray(n_at, dtype=np.int64), transfer=T,
                         a=np.ascontiguousarray(np.stack([arr.a * 0.98] * S)), bu=pert(arr.bu), bd=pert(arr.bd),
                         ce=pert(arr.ce), deu=pert(arr.deu), ded=pert(arr.ded), cx=pert(arr.cx), dxu=pert(arr.dxu),
                         dxd=pert(arr.dxd), tone=pert(arr.tone))


@pytest.mark.parametrize("name", ["nb", "fir-norm-online", "nb-clamps", "nb-one-tone-in-the-pass-9-modes", "nb-J2-K1-one-tone-17-modes",
                                  "multichannel-nb-J2-K2", "multichannel-nb-J2-K1-clamps", "nb-two-tones-rotated"])
@pytest.mark.parametrize("transfer", [True, False])
def test_kernel_equals_twin_across_switches(name, transfer):
    """Two plants taking over (samples 70 and 181, with and without a state map), every path of the loop's
    plant step: kernel and twin agree to 1e-12 of each record (test_engine's rule)."""
    args = _case(**CASES[name])
    sw = _random_switches(args[0], [70, 181], seed=3, transfer=transfer)
    fast = loop_kernel(*args, sw)
    slow = loop_reference(*args, sw)
    _same(fast, slow)
    plain = loop_kernel(*args)     # and the switches did change the run
    assert _rel(fast.tail_physical_error, plain.tail_physical_error) > 1e-3


def _rotor_run(scn, changes=(), mesh_step=None, duration_s=0.4, **kw):
    from avc.engine.rotor import rotor_loop

    rl = rotor_loop(scn, "c4", 300.0, duration_s, mesh_step=mesh_step)
    cfg = FxLMSConfig(form="narrowband", harmonics=(1,), mu_fraction=0.1)
    return rl, start_closed_loop(rl.plant, rl.drive, cfg, displacement_outputs=rl.displacement_outputs,
                                 full_records=True, plant_changes=changes, **kw)


@pytest.fixture(scope="module")
def scn():
    return avc.load_scenario()


def test_a_switch_to_the_same_plant_changes_nothing(scn):
    """The rotor (c4, 300 Hz, closed loop) with the same plant taking over at 0.2 s, the identity map or
    the modal map of a zero drift (Phi^T M Phi = I to round-off): every record equals the run on one
    plant to 1e-9 of its peak (the map's round-off through 0.2 s of the loop; measured ~1e-12)."""
    rl, plain = _rotor_run(scn)
    same = rotor_changes(scn, rl, StiffnessDrift("bearing_k_n_per_m", 0.0, 0.2))
    for changes in ((PlantChange(4000, rl.plant, None),), same):
        _, run = _rotor_run(scn, changes)
        for f in ("error", "force", "actuator_displacement", "weights"):
            assert _rel(getattr(run.records, f), getattr(plain.records, f)) <= 1e-9, f
        assert _rel(run.reference().error, plain.reference().error) <= 1e-9


def test_a_step_to_the_same_frequency_is_the_constant_speed_run(scn):
    """fxlms_case with a mesh step from 300 Hz to 300 Hz equals the constant-speed case (the same numbers)."""
    from avc.studies.fxlms import fxlms_case

    a = fxlms_case(scn, "c4", mesh_hz=300.0, duration_s=0.2)
    b = fxlms_case(scn, "c4", mesh_hz=300.0, duration_s=0.2, mesh_step=(0.1, 300.0))
    assert b["mesh_step"] == [0.1, 300.0]
    for k in ("attenuation_db", "residual_db", "uncontrolled_db", "force_n", "mu"):
        assert np.allclose(a[k], b[k], rtol=1e-9, atol=0), k


# ------------------------------------------------------------------ the state map on a 3-mass chain

def _chain(k_mid):
    """Masses of 1, 2 and 3 kg in a line, springs to ground at both ends (1e6 and 1.5e6 N/m) and between
    them (k_mid between masses 1 and 2, 2e6 N/m between 2 and 3): (M, K)."""
    M = np.diag([1.0, 2.0, 3.0])
    k = [1e6, k_mid, 2e6, 1.5e6]
    K = np.array([[k[0] + k[1], -k[1], 0], [-k[1], k[1] + k[2], -k[2]], [0, -k[2], k[2] + k[3]]])
    return M, K


def _chain_plant(k_mid):
    M, K = _chain(k_mid)
    ms = modal_solution(M, K, zeta=0.02)
    f = np.zeros((3, 2))
    f[2, 0], f[0, 1] = 1.0, 1.0          # "te": a force on mass 3 (held); "act": a force on mass 1
    names = ("x1", "x2", "x3")
    mp = ModalPlant(omega_rad_s=ms.omega_rad_s, zeta=ms.zeta, b_modal=ms.phi.T @ f, c_disp=ms.phi,
                    input_names=("te", "act"), output_names=names)
    outs = [(n, "disp") for n in names] + [(n, "vel") for n in names]
    pl = Plant.from_discrete_modal(discretize(mp, FS), outputs=outs, disturbance_inputs=("te",),
                                   actuator_inputs=("act",), error_outputs=[f"{n}_{k}" for n, k in outs])
    return pl, M, K, ms.phi


def test_the_physical_state_is_continuous_across_a_stiffness_change():
    """The middle spring of the chain goes from 1e6 to 1.6e6 N/m at sample 300 of a random held force: the
    displacements and velocities at the switch equal those of the run on the old plant (to 1e-10 of their
    peak: exact for the complete basis), so the kinetic energy is continuous and the potential energy
    jumps by dk (x1 - x2)^2 / 2 exactly (1e-9)."""
    old, M, K_old, phi_old = _chain_plant(1e6)
    new, _, K_new, phi_new = _chain_plant(1.6e6)
    n_sw, N = 300, 400
    rng = np.random.default_rng(5)
    d = 1e3 * rng.standard_normal(N)
    from avc.engine.drive import array_drive

    drive = array_drive(FS, disturbance=d)
    cfg = FxLMSConfig(form="narrowband", harmonics=(1,), mu=1e-30)
    change = PlantChange(n_sw, new, modal_transfer(M, phi_old, phi_new))
    kw = dict(full_records=True, check_stability=False)
    ref = start_closed_loop(old, drive, cfg, **kw).reference().tail_physical_error   # (open loop)
    sw = start_closed_loop(old, drive, cfg, plant_changes=(change,), **kw).reference().tail_physical_error
    n_tail = N - ref.shape[0]
    i = n_sw - n_tail
    assert i > 0
    assert _rel(sw[:i], ref[:i]) <= 1e-12               # the same plant up to the switch
    x, v = ref[i, :3], ref[i, 3:]                       # the old plant's state at the switch instant
    xs, vs = sw[i, :3], sw[i, 3:]
    assert np.max(np.abs(xs - x)) <= 1e-10 * np.max(np.abs(ref[:, :3]))
    assert np.max(np.abs(vs - v)) <= 1e-10 * np.max(np.abs(ref[:, 3:]))
    ke_old, ke_new = 0.5 * v @ M @ v, 0.5 * vs @ M @ vs
    assert abs(ke_new - ke_old) <= 1e-9 * ke_old
    dpe = 0.5 * xs @ K_new @ xs - 0.5 * x @ K_old @ x
    assert abs(dpe - 0.5 * 0.6e6 * (x[0] - x[1]) ** 2) <= 1e-9 * 0.5 * x @ K_old @ x
    assert _rel(sw[i + 5:], ref[i + 5:]) > 1e-3         # and the new plant does respond otherwise


# ------------------------------------------------------------------ the step against a continuous model

def test_open_loop_response_through_a_step_is_the_continuous_one():
    """The 3-mass chain driven by a continuous TE tone cos(phi(t)) on mass 3 whose frequency steps from
    180 to 260 Hz at 0.03 s (phase continuous): the sampled displacements of the loop's open-loop pass
    against scipy.signal.lsim of the continuous modal model on a 16x finer grid with the analytic
    cos(phi(t)): within 1e-5 of the peak (measured 1.8e-6 at 16x and 1.1e-7 at 64x: lsim's own second-order
    error of the linear hold between its points; the loop's increments are exact on both sides of the step)."""
    pl, M, K, phi = _chain_plant(1e6)
    N, n_s = 1200, 600
    exc = stepped_excitation(mesh_excitation(FS, N / FS, mesh_hz=180.0, teeth=1, te_amp_m=(1.0,)), n_s / FS, 260.0)
    drive = mesh_drive(exc)
    cfg = FxLMSConfig(form="narrowband", harmonics=(1,), mu=1e-30)
    run = start_closed_loop(pl, drive, cfg, full_records=True, check_stability=False, tail_s=(N - 1) / FS)
    y = run.reference().tail_physical_error[:, :3]
    # the continuous model: q'' + 2 zeta w q' + w^2 q = phi^T f cos(phi(t)), x = Phi q, from rest
    ms = modal_solution(M, K, zeta=0.02)
    w, z = ms.omega_rad_s, ms.zeta
    b = ms.phi.T @ np.array([0.0, 0.0, 1.0])
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.diag(w ** 2), -np.diag(2 * z * w)]])
    B = np.concatenate([np.zeros(3), b])[:, None]
    C = np.hstack([ms.phi, np.zeros((3, 3))])
    up = 16
    t = np.arange((N - 1) * up + 1) / (FS * up)
    t_s = n_s / FS
    ph = np.where(t < t_s, 2 * np.pi * 180.0 * t, 2 * np.pi * 180.0 * t_s + 2 * np.pi * 260.0 * (t - t_s))
    _, yc, _ = lsim((A, B, C, np.zeros((3, 1))), np.cos(ph), t)
    yc = yc[::up]
    ny = y.shape[0]
    assert _rel(y, yc[N - ny:]) <= 1e-5


# ------------------------------------------------------------------ the drift's staircase refines

def test_drift_segments_converge_as_they_refine(scn):
    """The rotor's bearings stiffening linearly by 50 % over 0.1-0.3 s in n = 4, 8, 16, 32 steps (the closed
    loop, each step at the drift's mid-stretch value): the error records of n and 2n differ less by at least
    1.8x per doubling (a staircase converges at first order in the max norm where the plant follows it
    quasi-statically; measured 2.7 and 2.3), and n = 16 against 32 by under 1 % of the error's peak."""
    rl, _ = _rotor_run(scn)
    errs = {}
    for m in (4, 8, 16, 32):
        ch = rotor_changes(scn, rl, StiffnessDrift("bearing_k_n_per_m", 0.5, 0.1, 0.3, m))
        assert len(ch) == m + 1 and ch[-1].at == int(round(0.3 * FS))
        _, run = _rotor_run(scn, ch)
        errs[m] = np.asarray(run.records.error[:, 0])
    d = [np.max(np.abs(errs[m] - errs[2 * m])) for m in (4, 8, 16)]
    assert d[0] > 0 and d[1] < d[0] / 1.8 and d[2] < d[1] / 1.8
    assert d[2] < 0.01 * np.max(np.abs(errs[32]))


# ------------------------------------------------------------------ the benchmark's cells beside theory

@pytest.mark.parametrize("condition", ["mesh-step", "drift-bearing-x1.5", "drift-bearing-x0.5-ramp"])
def test_reconvergence_after_a_change_is_the_narrowband_theory(scn, condition):
    """fxlms-nb (mu 0.1 mu_max on the nominal plant) on the rotor, 1 s: after the change the line's envelope
    decays with the time constant of the narrowband theory for the model error the change leaves (the step:
    psi = 0, the model scheduled at the new line; the drift: S_after / S_before = rho e^{j psi}, the model
    nominal): within 5 % of the exact loop's adaptation pole on the plant after the change (measured within
    1 %), within 20 % of the small-mu 1 / (a rho cos psi) (measured 1-11 %: the step raises |S|, so mu is a
    larger fraction of the bound at the new line), and the 20 dB recovery within 20 % of 2.30 tau (measured
    2-12 %)."""
    from avc.studies import controllers as cb

    settings = dict(concept="c4", mesh_hz=300.0, duration_s=1.0, seed=0)
    v = cb.DEFAULT_VARIANTS["fxlms-nb"]
    nom = cb.run_cell(scn, v, cb.DEFAULT_CONDITIONS["nominal"], settings)
    cell = cb.run_cell(scn, v, cb.DEFAULT_CONDITIONS[condition], settings, mu=nom["mu"], leak=nom["leak"])
    assert not cell["diverged"]
    assert cell["change_s"] == pytest.approx(0.4 if condition.endswith("-ramp") else 0.5, rel=1e-12)
    if condition == "mesh-step":
        assert cell["model_error_rho"] == pytest.approx(1.0, abs=1e-12) and abs(cell["model_error_psi_deg"]) < 1e-9
    else:
        assert abs(cell["model_error_psi_deg"]) > 1.0     # the drift does move the path's phase
    # the first convergence (before the change) is the nominal cell's
    assert cell["tau_fit_s"] == pytest.approx(nom["tau_fit_s"], rel=0.01)
    assert cell["tau_after_fit_s"] == pytest.approx(cell["tau_after_eigen_s"], rel=0.05)
    assert cell["tau_after_fit_s"] == pytest.approx(cell["tau_after_theory_s"], rel=0.2)
    assert cell["recovered_after_s"] == pytest.approx(cell["recovered_theory_s"], rel=0.2)


def test_a_drift_beyond_90_deg_diverges_as_the_theory_says():
    """One mode at 2 kHz (zeta 0.05) controlled at 1.9 kHz, just below it; its stiffness drops 25 % at 0.15 s,
    moving the mode below the line: S_after / S_before turns by psi = -107 deg, and the loop (mu 0.05 mu_max,
    the nominal model) that had converged grows after the change at the theory's rate -a rho cos psi > 0
    (a = mu |S_before|^2 / 2) within 20 % (measured 120 dB/s against 122)."""
    from avc.engine.paths import secondary_path
    from avc.studies import controller_theory as th

    def one_mode(k_scale):
        wn = 2 * np.pi * 2000.0 * math.sqrt(k_scale)
        mp = ModalPlant(omega_rad_s=np.array([wn]), zeta=np.array([0.05]), b_modal=np.array([[1e8, 5e3]]),
                        c_disp=np.array([[1.0]]), input_names=("te", "act"), output_names=("x",))
        return Plant.from_discrete_modal(discretize(mp, FS), outputs=[("x", "disp")], disturbance_inputs=("te",),
                                         actuator_inputs=("act",), error_outputs=["x_disp"])

    p0, p1 = one_mode(1.0), one_mode(0.75)
    f = 1900.0
    s0, s1 = secondary_path(p0, [f], 1)[0, 0, 0], secondary_path(p1, [f], 1)[0, 0, 0]
    psi = math.degrees(np.angle(s1 / s0))
    assert abs(psi) > 90
    exc = mesh_excitation(FS, 0.4, mesh_hz=f, teeth=1, te_amp_m=(1e-6,))
    cfg = FxLMSConfig(form="narrowband", harmonics=(1,), mu_fraction=0.05)
    # one mass-normalised mode whose shape does not change: q and q' are kept
    pend = start_closed_loop(p0, mesh_drive(exc), cfg, plant_changes=(PlantChange(3000, p1, np.eye(2)),))
    run = pend.result()
    lvl, t = np.asarray(run.line_db[0], float), np.asarray(run.line_t_s, float)
    assert np.max(lvl[(t > 0.12) & (t < 0.15)]) < np.max(lvl[:5]) - 60      # it had converged before
    sel = (t > 0.2) & (t < 0.39)
    slope = np.polyfit(t[sel], lvl[sel], 1)[0]
    a = th.effective_a(pend.mu, abs(s1), abs(s0))
    growth = -th.LOG10_E_DB * a * math.cos(math.radians(psi)) * FS      # dB/s
    assert growth > 0 and slope == pytest.approx(growth, rel=0.2)


@pytest.mark.parametrize("kw, param", [
    (dict(mesh_step=(0.5, 330.0)), "mesh_step"),                       # after the run's end
    (dict(mesh_step=(0.1, 330.0), mesh_hz_end=400.0), "mesh_step"),    # a step and a run-up
    (dict(mesh_step=330.0), "mesh_step"),
    (dict(drift=StiffnessDrift("housing_mass_kg", 0.5, 0.1)), "drift"),
    (dict(drift=StiffnessDrift("bearing_k_n_per_m", -1.5, 0.1)), "drift"),
    (dict(drift=StiffnessDrift("bearing_k_n_per_m", 0.5, 0.1, 0.05)), "drift"),   # ends before it starts
    (dict(drift=StiffnessDrift("bearing_k_n_per_m", 0.5, 0.1), mesh_hz_end=400.0), "drift"),
    (dict(drift="bearing"), "drift"),
])
def test_bad_step_or_drift_names_the_parameter(scn, kw, param):
    from avc.studies.fxlms import fxlms_case

    with pytest.raises(avc.InputError) as ei:
        fxlms_case(scn, "c4", mesh_hz=300.0, duration_s=0.2, **kw)
    assert ei.value.parameter == param


@pytest.mark.parametrize("cond", [
    dict(drift_parameter="nope", drift_fraction=0.5),
    dict(mesh_step_ratio=1.1, runup_ratio=1.5),
    dict(drift_parameter="bearing_k_n_per_m", drift_fraction=0.5, change_at=0.8, drift_span=0.3),
])
def test_a_bad_change_condition_names_the_conditions(scn, cond):
    from avc.studies import controllers as cb

    with pytest.raises(avc.InputError) as ei:
        avc.controller_benchmark(scn, ["fxlms-nb"], [cb.Condition("bad", **cond)], quick=True, edges=False)
    assert ei.value.parameter == "conditions"


def test_the_report_puts_the_reconvergence_beside_its_theory(scn, tmp_path):
    """The report's after-change table holds each change cell's measured and predicted numbers, and the
    JSON of the same matrix is the same twice (the drift's plants and maps are made afresh each time)."""
    from avc.report.controllers import change_lines, write_report

    kw = dict(duration_s=0.5, edges=False)
    conds = ["nominal", "mesh-step", "drift-bearing-x1.5"]
    b = avc.controller_benchmark(scn, ["fxlms-nb"], conds, **kw)
    assert avc.controller_benchmark(scn, ["fxlms-nb"], conds, **kw).to_json() == b.to_json()
    rows = change_lines(b)[2:]
    assert len(rows) == 2
    for row, cond in zip(rows, conds[1:]):
        c = b.cell("fxlms-nb", cond)
        assert f"| {cond} |" in row and f"{c.tau_after_fit_s:.3g}" in row
        assert f"{c.tau_after_theory_s:.3g}" in row and f"{c.model_error_psi_deg:.3g}" in row
    write_report(b, tmp_path / "rep")
    assert "## After a change during the run" in (tmp_path / "rep" / "report.md").read_text()
    assert b.cell("fxlms-nb", "nominal").change_s is None
