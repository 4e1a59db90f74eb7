"""The assembled geared rotor: structure of M and K, modes, DOF map, paper's modal statements."""
import numpy as np
import pytest

from plant import elements
from plant.modal import modal_solution
from plant.rotor import RotorParams, build_rotor, concept_vector, energy_fractions, mode_labels


@pytest.fixture(scope="module", params=[False, True], ids=["75dof", "76dof"])
def built(request):
    m = build_rotor(RotorParams(), concept2=request.param)
    return m, modal_solution(m.M, m.K, 0.05)


def test_dof_count_symmetry_definiteness_and_mass_normalisation(built):
    m, ms = built
    assert m.n_dof == (76 if m.concept2 else 75)
    assert np.array_equal(m.M, m.M.T) and np.array_equal(m.K, m.K.T)
    np.linalg.cholesky(m.M)  # raises unless M is positive definite
    n = m.n_dof
    np.testing.assert_allclose(ms.phi.T @ m.M @ ms.phi, np.eye(n), atol=1e-10)
    kq = ms.phi.T @ m.K @ ms.phi
    np.testing.assert_allclose(np.diag(kq), ms.omega_rad_s ** 2, rtol=1e-8, atol=1e-6)
    off = kq - np.diag(np.diag(kq))
    assert np.max(np.abs(off)) < 1e-8 * np.max(np.abs(np.diag(kq)))
    # K is positive semi-definite with exactly one zero eigenvalue: the torsional roll
    assert int(np.sum(ms.omega_rad_s == 0.0)) == 1


def test_rigid_mode_is_the_rolling_roll(built):
    m, ms = built
    r = ms.phi[:, ms.omega_rad_s == 0][:, 0]
    p = m.params
    # rigid rolling: R_g theta_g + R_p theta_p = 0 and no strain anywhere
    assert abs(p.gear_base_radius_m * r[m.dof["gear_theta"]] + p.pinion_base_radius_m * r[m.dof["pinion_ty"]]) \
        < 1e-9 * np.max(np.abs(r)) * p.gear_base_radius_m
    assert np.max(np.abs(m.K @ r)) < 1e-6 * np.max(np.abs(m.K)) * np.max(np.abs(r))
    # no translation in the roll
    transl = [i for i, nm in enumerate(m.dof_names) if nm.endswith(".uz")]
    assert np.max(np.abs(r[transl])) < 1e-9 * np.max(np.abs(r))


def test_dof_numbering_matches_the_spec():
    m = build_rotor()
    one = {k: v + 1 for k, v in m.dof.items()}  # 1-based as in gear_rotor.md
    assert (one["pinion_uz"], one["pinion_ty"], one["gear_uz"], one["gear_ty"]) == (22, 24, 58, 60)
    assert (one["c3"], one["c4"], one["motor"], one["load"], one["housing"]) == (46, 61, 73, 74, 75)
    assert build_rotor(RotorParams(c4_side="out")).dof["c4"] + 1 == 55
    m2 = build_rotor(concept2=True)
    assert m2.dof["gear_body"] + 1 == 76 and m2.dof["gear_theta"] + 1 == 76
    # node positions of the node table (mm)
    np.testing.assert_allclose(m.node_x_m["driving"][[3, 7, 11]] * 1e3, [65.0, 139.0, 213.0], atol=1e-9)
    np.testing.assert_allclose(m.node_x_m["driven"][[3, 7, 8, 11]] * 1e3, [65.0, 140.5, 159.375, 216.0],
                               atol=1e-9)


def test_global_mesh_stiffness_and_te_force_are_eq3_and_eq9():
    m = build_rotor()
    p = m.params
    idx = [m.dof[k] for k in ("gear_uz", "gear_tx", "gear_ty", "pinion_uz", "pinion_tx", "pinion_ty")]
    Kmesh = p.mesh_k_n_per_m * np.outer(m.mesh_c, m.mesh_c)
    np.testing.assert_allclose(Kmesh[np.ix_(idx, idx)],
                               elements.paper_eq3(p.mesh_k_n_per_m, p.gear_base_radius_m, p.pinion_base_radius_m),
                               rtol=1e-15, atol=0)
    assert np.count_nonzero(Kmesh) == np.count_nonzero(Kmesh[np.ix_(idx, idx)])
    F = m.te_force
    assert sorted(np.flatnonzero(F) + 1) == [22, 24, 58, 60]
    np.testing.assert_array_equal(F[idx], elements.paper_eq9(p.mesh_k_n_per_m, p.gear_base_radius_m,
                                                             p.pinion_base_radius_m))


def test_concept_vectors():
    m = build_rotor()
    f = {c: concept_vector(m, c) for c in ("c1_torque", "c1_force", "c3", "c4")}
    assert [int(np.flatnonzero(v)[0]) + 1 for v in f.values()] == [60, 58, 46, 61]
    r3 = concept_vector(m, "c3", "reaction")
    assert r3[m.dof["housing"]] == -1 and r3[m.dof["c3"]] == 1 and np.count_nonzero(r3) == 2
    m2 = build_rotor(concept2=True)
    f2 = concept_vector(m2, "c2")
    assert f2[75] == 1 and f2[59] == -1 and np.count_nonzero(f2) == 2
    with pytest.raises(ValueError, match="unknown concept"):
        concept_vector(m, "c9")
    with pytest.raises(ValueError, match="76-DOF"):
        concept_vector(m, "c2")


def test_total_mass_and_polar_inertia_are_conserved_by_assembly():
    """Rigid translation of everything: u^T M u equals the sum of all translating masses."""
    m = build_rotor()
    p = m.params
    u = np.array([1.0 if nm.endswith(".uz") else 0.0 for nm in m.dof_names])
    shaft_mass = p.density_kg_m3 * np.pi * p.shaft_radius_m ** 2 * (p.driving_shaft_length_m + p.driven_shaft_length_m)
    # stubs: their clamped far ends do not move; the free half of a consistent-mass beam has u^T M u =
    # m * 156/420 for end 1 only
    stub = p.density_kg_m3 * np.pi * p.stub_radius_m ** 2 * p.stub_length_m * 156 / 420
    expected = shaft_mass + 2 * stub + 2 * p.coupling_mass_kg + p.gear_mass_kg + p.pinion_mass_kg + p.housing_mass_kg
    assert u @ m.M @ u == pytest.approx(expected, rel=1e-12)


def test_paper_modal_statements():
    m = build_rotor()
    ms = modal_solution(m.M, m.K, 0.05)
    f = ms.f_hz
    labels = mode_labels(m, ms)
    fr = energy_fractions(m, ms.phi)
    # gear-pair torsion mode within 150-260 Hz with theta_g ~ -theta_p
    tors = [i for i in range(len(f)) if 150 <= f[i] <= 260]
    assert len(tors) == 1
    i = tors[0]
    ratio = ms.phi[m.dof["gear_ty"], i] / ms.phi[m.dof["pinion_ty"], i]
    assert ratio == pytest.approx(-1.0, abs=0.1)
    assert labels[i].startswith("torsion, gear pair")
    # mesh mode 6-8 kHz with most strain energy in the mesh
    mesh = [i for i in range(len(f)) if fr["mesh strain"][i] > 0.5]
    assert len(mesh) == 1 and 6000 <= f[mesh[0]] <= 8000
    # gear_rotor.md: 6.93 kHz with the [T] I_y (paper: ~7 kHz); ROSS golden values below
    assert f[mesh[0]] == pytest.approx(6927.0, rel=1e-4)


def test_stub_lies_outboard_assembled_coupling_entry():
    """gear_rotor.md §3: the stub is on x in [-L_stub, 0] with end 2 at the coupling node, so the
    assembled K(coupling u_z, coupling theta_x) = 6EI_s/L_s^2 (shaft element, end 1) - 6EI_stub/L_stub^2
    (stub element, end 2). Folding the stub over the shaft gives + instead of - (+4.146e6 N)."""
    m = build_rotor()
    p = m.params
    E = p.youngs_modulus_pa
    L_s = m.node_x_m["driving"][1] - m.node_x_m["driving"][0]
    I_s = np.pi * p.shaft_radius_m ** 4 / 4
    I_st = np.pi * p.stub_radius_m ** 4 / 4
    expected = 6 * E * I_s / L_s ** 2 - 6 * E * I_st / p.stub_length_m ** 2
    assert expected == pytest.approx(-2.012e6, rel=1e-3)        # the figure
    for node in (0, 12):   # drv1 (C1, motor stub) and dvn1 (C2, load stub)
        u, tx = 3 * node, 3 * node + 1
        assert m.K[u, tx] == pytest.approx(expected, rel=1e-12)
        assert m.K[tx, u] == m.K[u, tx]
    # the consistent mass: the stub adds its end-2 term -22 L m/420
    L_st = p.stub_length_m
    m_st = p.density_kg_m3 * np.pi * p.stub_radius_m ** 2 * L_st
    m_s = p.density_kg_m3 * np.pi * p.shaft_radius_m ** 2 * L_s
    assert m.M[0, 1] == pytest.approx(22 * L_s * m_s / 420 - 22 * L_st * m_st / 420, rel=1e-12)


# Golden values from an independent FE code: ROSS 3.1.0 (petrobras/ross) built to gear_rotor.md with
# the outboard stubs (issue 8, "Physics corrections"; gear_rotor.md §3). Hz, baseline scenario.
ROSS_MODES_HZ = {"housing bounce": 25.35, "drive-line torsion": 40.62, "gear-pair torsion": 192.30,
                 "shaft bending 1": 284.35, "shaft bending 2": 317.60, "mesh": 6927.0}


def test_baseline_modes_equal_ross_golden():
    m = build_rotor()
    ms = modal_solution(m.M, m.K, 0.05)
    f = ms.f_hz[ms.f_hz > 0]
    ours = {"housing bounce": f[0], "drive-line torsion": f[1], "gear-pair torsion": f[2],
            "shaft bending 1": f[3], "shaft bending 2": f[4], "mesh": ms.f_hz[np.argmin(np.abs(ms.f_hz - 6927))]}
    labels = mode_labels(m, ms)
    nz = [lab for lab, w in zip(labels, ms.omega_rad_s) if w > 0]
    assert nz[0] == "housing bounce" and nz[1] == "torsion, drive line" and nz[2].startswith("torsion, gear pair")
    for k, ref in ROSS_MODES_HZ.items():
        # ROSS printed to 4-5 significant figures: agree within half a unit of its last digit
        tol = 0.05 if ref > 1000 else 0.005
        assert abs(ours[k] - ref) <= tol, (k, ours[k], ref)


def test_element_refinement_leaves_low_modes_unchanged():
    f = []
    for r in (1, 2, 4):
        m = build_rotor(RotorParams(element_refinement=r))
        ms = modal_solution(m.M, m.K)
        f.append(ms.f_hz[ms.f_hz < 1000])
        assert m.n_dof == 6 * (11 * r + 1) + 3
    assert len(f[0]) == len(f[1]) == len(f[2])
    # converged from above; the paper's node count is within 0.05 Hz below 1 kHz
    assert np.all(np.abs(f[0] - f[2]) < 0.05), f[0] - f[2]
    # Rayleigh-Ritz: the refined mesh's modes lie at or below the coarse ones, up to the eigensolver's
    # round-off, which for mode i is eps lambda_max / lambda_i relative in lambda (half that in f): the
    # lowest modes move by less than it under refinement (25.35 Hz: 7e-8 Hz, on the order of the
    # round-off, whose sign differs between CPUs), so those are judged within it; a mode that rises by more
    # than its round-off fails
    m4 = build_rotor(RotorParams(element_refinement=4))
    f_max = modal_solution(m4.M, m4.K).f_hz.max()
    flex = f[2] > 0                  # (rigid-body modes, 0 Hz, are judged to 1e-9 Hz)
    tol = np.full(f[2].shape, 1e-9)
    tol[flex] = 0.5 * np.finfo(float).eps * (f_max / f[2][flex]) ** 2 * f[2][flex]
    assert np.all(f[0] >= f[2] - tol), (f[0] - f[2], tol)


def test_concept2_modes():
    m = build_rotor(concept2=True)
    f = modal_solution(m.M, m.K).f_hz
    # the isolator's new modes, 14.51 and 142.18 Hz (gear_rotor.md §2: "near 14.5 and 142 Hz"); they are
    # torsional, so the outboard-stub correction leaves them unchanged
    assert np.min(np.abs(f - 14.507)) < 0.002 and np.min(np.abs(f - 142.179)) < 0.002
    kt = m.params.concept2_kt_nm_per_rad
    assert kt == pytest.approx(31.9, rel=2e-3)



def test_a_displacement_error_on_the_rotor_names_the_rigid_mode():
    """FxLMS on the actuator displacement as the error: the drive line's rigid roll is a double pole at
    z = 1 that the loop cannot stabilise, coupled physically for c1_torque (its torque turns the roll,
    its coordinate is the roll's rotation) and, for c4, by the eigen-solver's round-off (1e-17 of the
    elastic participations). Both are refused with that reason, not a phase error; the acceleration,
    which does not see the roll's double integrator, runs."""
    import dataclasses

    import avc

    scn = avc.load_scenario()
    d = 1e-6 * np.cos(2 * np.pi * 300.0 * np.arange(20_000) / scn.time.fs_hz)
    for concept in ("c4", "c1_torque"):
        p = avc.rotor_plant(scn, concept)
        with pytest.raises(avc.StabilityError, match="rigid-body mode"):
            avc.fxlms(dataclasses.replace(p, error_outputs=(1,)), disturbance=d, form="narrowband",
                      frequencies_hz=[300.0])
        run = avc.fxlms(p, disturbance=d, form="narrowband", frequencies_hz=[300.0])
        assert not run.diverged and run.attenuation_db[0] > 60.0
