"""Frequency-domain study: FRFs three ways, required force, piezo, SI, the paper's comparative claims."""
import control
import numpy as np
import pytest

from avc.studies.frequency import PARAMETRIC_CASES, RotorFRF, band_summary, concept_study, parametric_study
from plant.modal import damping_matrix, state_space
from plant.piezo import PiezoParams, piezo_drive
from plant.rotor import CONCEPTS, RotorParams, concept_vector, modal_plant

F_CHECK = np.array([100.0, 192.3, 284.35, 493.2, 1000.0, 6927.0])   # near the modes and the 3/4 cross-point


@pytest.fixture(scope="module")
def study(baseline):
    return concept_study(baseline)


@pytest.mark.parametrize("concept", CONCEPTS)
def test_python_control_equals_modal_sum_and_direct_solve(concept):
    p = RotorParams()
    mp = modal_plant(p, concept)
    sys = state_space(mp)
    w = 2 * np.pi * F_CHECK
    fr = control.frequency_response(sys, w)
    H_ctrl = np.asarray(fr.complex)  # (n_out, n_in, n_f)
    H_modal = mp.receptance(F_CHECK)  # (n_f, n_out, n_in)
    rel = np.abs(np.moveaxis(H_ctrl, 2, 0) - H_modal) / np.abs(H_modal)
    assert rel.max() < 1e-9, rel.max()
    # direct damped solve (K - w^2 M + i w C) x = f with the modal damping matrix
    pl = RotorFRF.build(p, concept2=(concept == "c2"))
    C = damping_matrix(pl.model.M, pl.modes)
    f_act = concept_vector(pl.model, concept)
    h = pl.unit("housing")
    for k, wk in enumerate(w):
        Z = pl.model.K - wk ** 2 * pl.model.M + 1j * wk * C
        X = np.linalg.solve(Z, np.column_stack([pl.model.te_force, f_act]))
        direct = np.array([[h @ X[:, 0], h @ X[:, 1]], [f_act @ X[:, 0], f_act @ X[:, 1]]])
        assert np.max(np.abs(direct - H_modal[k]) / np.abs(H_modal[k])) < 1e-6


def test_required_force_cancels_the_housing_response(baseline, study):
    """Applying F_r together with the TE leaves zero housing motion (Eq. 12-13), checked by a direct solve."""
    for concept in ("c1_torque", "c1_force", "c3", "c4", "c2"):
        pl = RotorFRF.build(baseline.rotor, concept2=(concept == "c2"))
        C = damping_matrix(pl.model.M, pl.modes)
        fv = concept_vector(pl.model, concept)
        for i in (0, 300, 800):
            w = 2 * np.pi * study.f_hz[i]
            load = pl.model.te_force * study.te_m + fv * study.force[concept][i]
            x = np.linalg.solve(pl.model.K - w * w * pl.model.M + 1j * w * C, load)
            x_te = np.linalg.solve(pl.model.K - w * w * pl.model.M + 1j * w * C, pl.model.te_force * study.te_m)
            # the direct solve agrees with the modal sum to ~1e-8 (conditioning), so cancellation to 1e-6
            assert abs(x[pl.model.dof["housing"]]) < 1e-6 * abs(x_te[pl.model.dof["housing"]])


def test_si_shared_by_concepts_1_3_4_and_torque_to_force(study):
    si = {c: study.si_db(c) for c in CONCEPTS}
    for c in ("c1_force", "c3", "c4"):
        np.testing.assert_array_equal(si[c], si["c1_torque"])
    assert np.mean(np.abs(si["c2"] - si["c1_torque"])) > 0.1  # concept 2 has its own plant
    np.testing.assert_allclose(study.force_n("c1_torque") * study.gear_radius_m,
                               np.abs(study.force["c1_torque"]), rtol=1e-15)
    np.testing.assert_allclose(study.force_n("c3"), np.abs(study.force["c3"]), rtol=0)
    # housing acceleration = -w^2 H_hTE e
    w = 2 * np.pi * study.f_hz
    np.testing.assert_allclose(study.housing_accel_te["baseline"], -w * w * study.h_hte["baseline"] * 10e-6,
                               rtol=1e-14)


def test_mesh_force_is_eq10(baseline, study):
    pl = RotorFRF.build(baseline.rotor)
    C = damping_matrix(pl.model.M, pl.modes)
    i = 400
    w = 2 * np.pi * study.f_hz[i]
    x = np.linalg.solve(pl.model.K - w * w * pl.model.M + 1j * w * C, pl.model.te_force * 10e-6)
    fm = baseline.rotor.mesh_k_n_per_m * (pl.model.mesh_c @ x - 10e-6)
    assert abs(study.mesh_force_n[i] - fm) < 1e-6 * abs(fm)
    # well below the mesh mode the mesh is quasi-static: |F_mesh| < K_m e
    assert np.all(np.abs(study.mesh_force_n) < baseline.rotor.mesh_k_n_per_m * 10e-6)


def test_piezo_formulas_against_a_hand_computed_case():
    pz = PiezoParams()
    w = 2 * np.pi * 500.0
    H = 1e-8 + 0j                      # K_p H = 4: Z_ext = Z_p / 4
    out = piezo_drive(np.array([w]), np.array([1.0 + 0j]), np.array([H]), pz)
    # by hand: F_b = F_r (Z_ext + Z_p)/Z_ext = 5 N; d33 = 17e-6/1000 = 1.7e-8 m/V
    # V = 5 / (4e8 * 1.7e-8) = 0.735294 V; Y = i w C0 (1 - 0.3 * Z_ext/(Z_ext + Z_p)) = i w C0 (1 - 0.3/5)
    V = 5.0 / 6.8
    Y = w * 150e-9 * 0.94
    assert out.blocked_force_n[0] == pytest.approx(5.0, rel=1e-14)
    assert abs(out.voltage_v[0]) == pytest.approx(V, rel=1e-14)
    assert out.admittance_s[0].imag == pytest.approx(Y, rel=1e-14) and abs(out.admittance_s[0].real) < 1e-20
    assert abs(out.current_a[0]) == pytest.approx(V * Y, rel=1e-14)
    assert out.power_va[0] == pytest.approx(0.5 * V * V * Y, rel=1e-14)
    assert out.z_ratio[0] == pytest.approx(0.25, rel=1e-14)
    # the impedance form of Eqs. 16 and 18 with a complex receptance
    H = (2e-9 - 3e-9j)
    s = 1j * w
    Zext, Zp = 1 / (s * H), pz.stiffness_n_per_m / s
    out = piezo_drive(np.array([w]), np.array([2.0]), np.array([H]), pz)
    assert out.blocked_force_n[0] == pytest.approx(2.0 * (Zext + Zp) / Zext, rel=1e-13)
    assert out.admittance_s[0] == pytest.approx(s * pz.capacitance_f * (1 - 0.3 * Zext / (Zext + Zp)), rel=1e-13)
    assert pz.blocked_force_n == pytest.approx(6800.0)


def test_paper_comparative_statements(study):
    s = band_summary(study)
    # concepts 1 (torque) and 2 need more force than 3 and 4 over >= 90 % of the band
    assert s["frac_c1_torque_above_c3_c4"] >= 0.9 and s["frac_c2_above_c3_c4"] >= 0.9
    # one 3/4 cross-point (single-coordinate variant), pinned within 1 % to THIS model's value: a
    # regression pin of the corrected rotor (stubs outboard of the couplings, gear_rotor.md §3), not a
    # paper number (the paper's 400-700 Hz band passed the old model's 509.1 Hz too). Regenerate with
    # `python -m avc concepts --json` (key crosspoint_hz; 493.16 Hz on the 901-point default grid).
    assert len(study.crosspoints_hz) == 1 and study.crosspoint_hz == pytest.approx(493.2, rel=0.01)
    # concept-1 force and concept 4 within 3 dB at the median
    assert abs(s["median_db_c1_force_minus_c4"]) < 3.0
    # concept 3 needs less than concept 4 above the cross-point, more below it
    f = study.f_hz
    above = f > study.crosspoint_hz + 20
    below = (f < study.crosspoint_hz - 20) & (f > 250)
    assert np.all(study.force_n("c3")[above] < study.force_n("c4")[above])
    assert np.mean(study.force_n("c3")[below] > study.force_n("c4")[below]) > 0.95


# The parametric cross-points of THIS (corrected) model, recorded as regression pins (model values, not
# the paper's): regenerate with `python -m avc parametric --json` (or avc.studies.frequency.parametric_study);
# measured 493.16 / 248.36 / 796.04 / 496.65 / 491.45 Hz. Keyed by (shaft diameter mm, bearing scale).
CROSSPOINT_PINS_HZ = {(9.52, 1.0): 493.2, (6.35, 1.0): 248.4, (12.7, 1.0): 796.0, (9.52, 0.5): 496.7,
                      (9.52, 2.0): 491.4}


def test_crosspoint_rises_with_shaft_diameter(baseline):
    """Pinned within 1 % (the 451-point grid moves them by < 0.01 %)."""
    rows = parametric_study(baseline, cases=[c for c in PARAMETRIC_CASES if c[1] == 1.0], points=451)
    by_d = {r["shaft_diameter_mm"]: r["crosspoint_hz"] for r in rows}
    assert by_d[6.35] < by_d[9.52] < by_d[12.7]
    for d, f in by_d.items():
        assert f == pytest.approx(CROSSPOINT_PINS_HZ[d, 1.0], rel=0.01), (d, f)
    for r in rows:
        assert abs(r["median_db_c1_force_minus_c4"]) < 3.0


def test_reaction_variant_uses_relative_receptance(baseline):
    st = concept_study(baseline, 200, 900, 15, "reaction", concepts=("c3", "c4"))
    pl = RotorFRF.build(baseline.rotor)
    w = 2 * np.pi * st.f_hz
    for c in ("c3", "c4"):
        f = concept_vector(pl.model, c, "reaction")
        Hrel = pl.frf(w, pl.unit(c), pl.unit(c)) - 2 * pl.frf(w, pl.unit(c), pl.unit("housing")) \
            + pl.frf(w, pl.unit("housing"), pl.unit("housing"))
        np.testing.assert_allclose(st.h_rr[c], Hrel, rtol=1e-10)
        np.testing.assert_allclose(st.h_rr[c], pl.frf(w, f, f), rtol=1e-12)
