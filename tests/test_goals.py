"""Control goals and their frequency-domain optimum (issue 24): FxLMS converges to the least-squares and the
minimum-norm forces, the kinetic-energy goal reaches the frequency-domain minimum, and each goal's
uncontrolled error is the one the concept study computes by its own path."""
import math

import numpy as np
import pytest

import avc
from avc.errors import InputError
from avc.studies.fxlms import fxlms_case
from avc.studies.goals import GOALS, goal_errors, goal_optimum, goal_plant

MESH_HZ = 300.0
SENSORS = ("housing", "housing.dvn_out", "housing.foot1")


@pytest.fixture(scope="module")
def rigid():
    return avc.load_scenario(overrides=["housing.model=rigid"])


def _run_goal_plant(scn, concept, goal, duration_s=3.0, **kw):
    """avc.fxlms on the goal plant, the TE's first harmonic as the disturbance; (run, steady tail slice)."""
    fs = scn.time.fs_hz
    n = np.arange(int(duration_s * fs))
    d = scn.time.te_harmonics_m[0] * np.cos(2 * np.pi * MESH_HZ * n / fs)
    run = avc.fxlms(goal_plant(scn, concept, goal, **kw), disturbance=d, form="narrowband", frequencies_hz=[MESH_HZ])
    return run, slice(-int(0.5 * fs), None)


@pytest.mark.parametrize("concept", ["c3", "c4"])
def test_more_sensors_than_actuators_fxlms_reaches_the_least_squares_forces(rigid, concept):
    """K = 3 housing sensors, J = 1: the converged FxLMS force is the least-squares force within 1 % (measured
    0.02 % for c3, 0.03 % for c4; the ZOH staircase alone is 0.04 % at 300 Hz) and each sensor's residual its
    predicted level within 0.05 dB."""
    opt = goal_optimum(rigid, concept, MESH_HZ, "points", sensors=SENSORS)
    assert opt.method == "least squares" and len(opt.names) == 3
    js = fxlms_case(rigid, concept, MESH_HZ, duration_s=3.0, sensors=SENSORS, snr_err_db=math.inf)
    assert js["force_n"][0] == pytest.approx(opt.force_n[0], rel=0.01)
    got = [s["residual_db"][0] for s in js["sensors"]]
    np.testing.assert_allclose(got, 20 * np.log10(np.abs(opt.residual)), atol=0.05)
    # cancelling at three points in the least-squares sense leaves one of them louder than without control
    assert np.any(np.abs(opt.residual) > np.abs(opt.uncontrolled))


def test_more_actuators_than_sensors_fxlms_reaches_the_minimum_norm_forces(rigid):
    """J = 2 (c3 + c4), K = 1: from zero weights FxLMS adapts only in the row space of S, so it ends at the
    minimum-norm cancelling forces (within 1 %, measured 0.07 %)."""
    opt = goal_optimum(rigid, "c3+c4", MESH_HZ, "point")
    assert opt.method == "minimum norm" and opt.cost_residual <= 1e-20 * opt.cost_uncontrolled
    js = fxlms_case(rigid, "c3+c4", MESH_HZ, duration_s=3.0, snr_err_db=math.inf)
    np.testing.assert_allclose([a["force_n"][0] for a in js["actuators"]], opt.force_n, rtol=0.01)


def test_as_many_actuators_as_sensors_cancel_exactly(rigid):
    """J = K = 2: the exact solution, residual 0 to 1e-9 of the uncontrolled error. (On the rigid housing two
    driven-shaft actuators need 11.1 N and 1.3 N for two points, against 2.6 N for the least-squares
    compromise of one: the two points are almost one direction for them.)"""
    opt = goal_optimum(rigid, "c3+c4", MESH_HZ, "points", sensors=SENSORS[:2])
    assert opt.method == "exact"
    assert np.all(np.abs(opt.residual) <= 1e-9 * np.abs(opt.uncontrolled).max())
    assert opt.force_n == pytest.approx([11.137, 1.287], abs=2e-3)


@pytest.mark.parametrize("concept", ["c3", "c1_torque"])
def test_kinetic_energy_goal_converges_to_the_frequency_domain_minimum(rigid, concept):
    """FxLMS on sqrt(m/2) u_z', sqrt(I_x/2) phi_x', sqrt(I_y/2) phi_y': the housing's mean kinetic energy over
    the steady tail is the least-squares minimum within 1 % (measured 0.11 % for c3, 0.30 % for c1_torque),
    and the command amplitude the optimum's within 1 %."""
    opt = goal_optimum(rigid, concept, MESH_HZ, "kinetic_energy")
    run, tail = _run_goal_plant(rigid, concept, "kinetic_energy")
    ke = float(np.mean(np.sum(run.error[tail] ** 2, axis=1)))
    assert ke == pytest.approx(opt.cost_residual, rel=0.01)
    amp = np.sqrt(2 * np.mean(run.command[tail] ** 2, axis=0))
    np.testing.assert_allclose(amp, np.abs(opt.command), rtol=0.01)
    assert opt.cost_residual < opt.cost_uncontrolled


def test_kinetic_energy_is_the_rigid_bodys(rigid):
    """The goal's uncontrolled cost is m |v|^2/4 + I_x |w_x|^2/4 + I_y |w_y|^2/4 (time means) from the modal
    plant's receptances of the housing's three DOFs, to 1e-9; the point housing has the bounce term only."""
    from plant.housing import box_inertias
    from plant.rotor import modal_plant

    h = rigid.housing
    ix, iy = box_inertias(100.0, h.length_x_m, h.length_y_m, h.length_z_m, h.body)
    w = 2 * np.pi * MESH_HZ
    H = modal_plant(rigid.rotor, "c3", extra_outputs=("housing.rx", "housing.ry")).receptance([MESH_HZ])[0]
    v = 1j * w * H[[0, 2, 3], 0] * rigid.time.te_harmonics_m[0]
    want = (100.0 * abs(v[0]) ** 2 + ix * abs(v[1]) ** 2 + iy * abs(v[2]) ** 2) / 4
    assert goal_optimum(rigid, "c3", MESH_HZ, "kinetic_energy").cost_uncontrolled == pytest.approx(want, rel=1e-9)
    point = avc.load_scenario()
    opt = goal_optimum(point, "c3", MESH_HZ, "kinetic_energy")
    assert opt.names == ("housing.ke_uz",)
    hp = modal_plant(point.rotor, "c3").receptance([MESH_HZ])[0, 0, 0]
    assert opt.cost_uncontrolled == pytest.approx(100.0 * abs(w * hp * 10e-6) ** 2 / 4, rel=1e-9)


def test_point_and_mesh_force_goals_agree_with_the_concept_study():
    """The one-point goal's force is the concept study's Eq.-13 force and the mesh-force goal's uncontrolled
    error the study's mesh force, each by its own code path, to 1e-9 (1-DOF housing)."""
    scn = avc.load_scenario()
    study = avc.concept_study(scn)
    i = int(np.argmin(np.abs(study.f_hz - MESH_HZ)))
    f = float(study.f_hz[i])
    for c in ("c3", "c4", "c1_torque"):
        opt = goal_optimum(scn, c, f, "point")
        assert opt.method == "exact"
        assert opt.force_n[0] == pytest.approx(study.force_n(c)[i], rel=1e-9), c
    mf = goal_optimum(scn, "c1_force", f, "mesh_force")
    assert mf.uncontrolled[0] == pytest.approx(study.mesh_force_n[i], rel=1e-9)
    assert abs(mf.residual[0]) <= 1e-9 * abs(mf.uncontrolled[0])


def test_every_goal_reports_what_the_others_got(rigid):
    opt = goal_optimum(rigid, "c3", MESH_HZ, "point", sensors=SENSORS)
    assert set(opt.others) == set(GOALS)
    assert opt.others["point"] == pytest.approx((opt.cost_uncontrolled, opt.cost_residual), rel=1e-12)
    # cancelling the housing's centre leaves the three points and the kinetic energy partly controlled at best
    assert opt.others["points"][1] > 0.1 * opt.others["points"][0]
    assert opt.to_dict()["method"] == "exact" and "reduction_db" in opt.to_dict()


def test_goal_inputs_are_checked(rigid):
    with pytest.raises(InputError, match="goal"):
        goal_optimum(rigid, "c3", MESH_HZ, "loudest")
    with pytest.raises(InputError, match="sensors"):
        goal_optimum(rigid, "c3", MESH_HZ, "points", sensors=("housing", "housing.roof"))
    with pytest.raises(InputError, match="weights"):
        goal_optimum(rigid, "c3", MESH_HZ, "points", sensors=SENSORS, weights=(1.0, -1.0, 1.0))
    with pytest.raises(InputError, match="mesh_force"):
        goal_plant(rigid, "c3", "mesh_force")
    from plant.rotor import build_rotor

    ge = goal_errors(build_rotor(rigid.rotor), "points", SENSORS, weights=(1.0, 2.0, 0.5))
    assert ge.rows[1] @ ge.rows[1] == pytest.approx(4 * 1.0 ** 2 * (1 + 0.0755 ** 2 + 0.0381 ** 2), rel=1e-3)


def test_goal_compare_side_by_side():
    """Both housing models, every goal and concept: on the 1-DOF housing every sensor reads one DOF, so the
    points goal is the point goal (forces to 1e-9) and its ranking the concept study's by force; the rigid
    housing puts the torque concepts first for the points and kinetic-energy goals (they quiet the couple)."""
    from avc.studies.goals import goal_compare

    scn = avc.load_scenario()
    cmp = goal_compare(scn, mesh_hz=(MESH_HZ,), fxlms_duration_s=None)
    assert len(cmp.rows) == 2 * 4 * 5 and all(r["fxlms_force_n"] is None for r in cmp.rows)
    row = {(r["housing"], r["goal"], r["concept"]): r for r in cmp.rows}
    for c in ("c1_torque", "c1_force", "c2", "c3", "c4"):
        assert row["point", "points", c]["force_n"] == pytest.approx(row["point", "point", c]["force_n"], rel=1e-9)
    study = avc.concept_study(scn)
    i = int(np.argmin(np.abs(study.f_hz - MESH_HZ)))
    f = float(study.f_hz[i])
    by_force = sorted(cmp.settings["concepts"], key=lambda c: goal_optimum(scn, c, f, "point").force_n[0])
    assert cmp.rankings["point"]["point"] == by_force
    assert cmp.rankings["rigid"]["points"][:2] == ["c1_torque", "c2"]
    assert row["rigid", "points", "c1_torque"]["reduction_db"] > 40.0 > 10.0 > row["rigid", "points", "c3"][
        "reduction_db"]
    assert row["rigid", "points", "c3"]["power_va"] > 0 and row["rigid", "points", "c1_force"]["power_va"] is None
    assert [v.split(":")[0] for v in cmp.verdicts] == list(GOALS)
    assert "changes the ranking" in cmp.verdicts[1] and "leaves the ranking" in cmp.verdicts[0]


def test_goal_compare_runs_fxlms_beside_each_optimum():
    """The FxLMS columns of goal_compare: the narrowband loop on each goal's loop plant, 2 s at 300 Hz, ends
    at the frequency-domain optimum's force within 1 % wherever it converged (measured: 0.25 % at most, the
    point goals' cancellation by the sampled loop) and never beats the optimum's reduction by more than
    the sampling leaves (0.1 dB; exact cancellations aside, both past 200 dB); mesh_force has no loop plant."""
    from avc.studies.goals import CANCELLED_DB, goal_compare

    cmp = goal_compare(avc.load_scenario(), goals=("point", "points", "mesh_force", "kinetic_energy"),
                       mesh_hz=(MESH_HZ,), concepts=("c1_torque", "c3"))
    ran = [r for r in cmp.rows if r["goal"] != "mesh_force"]
    assert all(r["fxlms_force_n"] is None for r in cmp.rows if r["goal"] == "mesh_force")
    assert len(ran) == 2 * 3 * 2 and sum(r["fxlms_converged"] for r in ran) >= 8
    for r in ran:
        if r["fxlms_converged"]:
            assert r["fxlms_force_n"] == pytest.approx(r["force_n"], rel=0.01), r
        if r["reduction_db"] < CANCELLED_DB:
            assert r["fxlms_reduction_db"] <= r["reduction_db"] + 0.1, r
    assert "FxLMS" in cmp.settings["fxlms"]


def test_compare_goal_cli(cli):
    import json

    r = cli("compare", "--goal", "points,kinetic_energy", "--mesh-hz", "300", "--json")
    assert r.returncode == 0, r.stderr
    js = json.loads(r.stdout)
    assert js["settings"]["goals"] == ["points", "kinetic_energy"] and len(js["rows"]) == 2 * 2 * 5
    r = cli("compare", "--goal", "loudest", "--mesh-hz", "300")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--goal" in r.stderr


@pytest.mark.parametrize("kind", ["disp", "vel"])
def test_sensors_read_in_displacement_or_velocity_give_the_same_forces(rigid, kind):
    """All sensors read in one kind scale together (by 1/(i w) or -1/w^2), so the optimum forces are the
    acceleration goal's (1e-12) and the costs scale by w^2 or w^4; FxLMS on the goal plant read that way
    reaches them within 1 % (measured 2e-4 % read in displacement, 6e-3 % in velocity)."""
    w = 2 * np.pi * MESH_HZ
    acc = goal_optimum(rigid, "c3", MESH_HZ, "points", sensors=SENSORS[:2])
    opt = goal_optimum(rigid, "c3", MESH_HZ, "points", sensors=SENSORS[:2], kind=kind)
    np.testing.assert_allclose(opt.command, acc.command, rtol=1e-12)
    assert opt.cost_uncontrolled == pytest.approx(acc.cost_uncontrolled / w ** (2 if kind == "vel" else 4), rel=1e-12)
    run, tail = _run_goal_plant(rigid, "c3", "points", sensors=SENSORS[:2], kind=kind)
    assert run.result.sensors and goal_plant(rigid, "c3", sensors=SENSORS[:2], kind=kind).output_names == tuple(
        f"{s}_{kind}" for s in SENSORS[:2])
    amp = np.sqrt(2 * np.mean(run.command[tail] ** 2, axis=0))
    np.testing.assert_allclose(amp, np.abs(opt.command), rtol=0.01)
