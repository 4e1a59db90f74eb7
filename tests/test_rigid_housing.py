"""The rigid housing (issue 24, docs/housing.rst): limits that give the 1-DOF model back, statics of the
mesh couple, a rigid body on springs, reciprocity, and the ROSS golden values with the rotations held."""
from dataclasses import replace

import numpy as np
import pytest

from plant.housing import HousingParams, box_inertias, housing_reactions
from plant.modal import damping_matrix, modal_solution
from plant.rotor import RotorParams, build_rotor, concept_vector, mode_labels, modal_plant, rotor_modes

RIGID = HousingParams(model="rigid")
F_HZ = np.array([30.0, 100.0, 192.3, 284.0, 500.0, 1000.0, 6927.0])


def _rigid(**kw):
    return RotorParams(housing=replace(RIGID, **kw))


def _drop(model, dofs):
    """M and K with ``dofs`` held at zero (rows and columns removed) and the kept indices."""
    keep = np.setdiff1d(np.arange(model.n_dof), dofs)
    return model.M[np.ix_(keep, keep)], model.K[np.ix_(keep, keep)], keep


def _modal_receptance(ms, f_in, c_out, f_hz):
    """sum_i (c.phi_i)(phi_i.f) / (w_i^2 - w^2 + 2 i zeta_i w_i w) on ``f_hz``."""
    w = 2 * np.pi * f_hz[:, None]
    den = ms.omega_rad_s ** 2 - w ** 2 + 2j * ms.zeta * ms.omega_rad_s * w
    return ((c_out @ ms.phi) * (ms.phi.T @ f_in) / den).sum(axis=1)


def test_box_inertias_closed_forms():
    # thin-walled cube 5 m a^2/18, solid cube m a^2/6 (to 1e-14)
    assert box_inertias(100.0, 0.3, 0.3, 0.3, "shell") == pytest.approx((5 * 100 * 0.09 / 18,) * 2, rel=1e-14)
    assert box_inertias(100.0, 0.3, 0.3, 0.3, "solid") == pytest.approx((100 * 0.09 / 6,) * 2, rel=1e-14)
    # a square tube along x (ends negligible: lx >> ly = lz = a) about x: four plates, m a^2 / 3
    ix, _ = box_inertias(12.0, 1e4, 0.2, 0.2, "shell")
    assert ix == pytest.approx(12.0 * 0.04 / 3, rel=1e-4)
    m = build_rotor(_rigid(body="solid", length_x_m=0.3, length_y_m=0.25, length_z_m=0.2))
    hd = list(m.housing_dofs)
    assert np.diag(m.M)[hd] == pytest.approx([100.0, 100 * (0.25 ** 2 + 0.04) / 12, 100 * (0.09 + 0.04) / 12],
                                              rel=1e-14)


def test_default_point_model_is_the_papers_75_dof_model():
    m = build_rotor()
    assert m.n_dof == 75 and m.housing_dofs == (74,) and m.dof_names[-1] == "housing.uz"
    # every housing point of the 1-DOF housing reads its one DOF
    for name, row in m.points.items():
        assert np.flatnonzero(row).tolist() == [74] and row[74] == 1.0, name


def test_rotations_constrained_give_the_point_model_exactly():
    """Holding phi_x, phi_y at zero leaves the 1-DOF model: the same M and K entry for entry, so the same modes
    and receptances (1e-9), and the tilt springs then go to ground as in the paper."""
    for concept2 in (False, True):
        pt = build_rotor(concept2=concept2)
        rg = build_rotor(_rigid(), concept2=concept2)
        assert rg.n_dof == pt.n_dof + 2
        M, K, keep = _drop(rg, list(rg.housing_dofs[1:]))
        assert np.array_equal(keep, np.arange(pt.n_dof))
        np.testing.assert_allclose(M, pt.M, rtol=0, atol=1e-15 * np.abs(pt.M).max())
        np.testing.assert_allclose(K, pt.K, rtol=0, atol=1e-15 * np.abs(pt.K).max())
        a, b = modal_solution(pt.M, pt.K), modal_solution(M, K)
        np.testing.assert_allclose(b.f_hz, a.f_hz, rtol=1e-9, atol=1e-9)
        h = np.zeros(pt.n_dof)
        h[pt.dof["housing"]] = 1.0
        for f in (pt.te_force, concept_vector(pt, "c2" if concept2 else "c3")):
            ha, hb = _modal_receptance(a, f, h, F_HZ), _modal_receptance(b, f, h, F_HZ)
            np.testing.assert_allclose(hb, ha, rtol=1e-9)


TE_REL = 2e-7


def test_rotational_inertias_to_infinity_give_the_point_model():
    """I_x, I_y x 1e12 (the rotations become two modes far below 0.1 Hz, rigid-body modes of the analysis):
    every elastic mode and the c3 receptance at the housing are the 1-DOF model's to 1e-9 (measured 5e-11,
    2.5e-10). The TE receptance to TE_REL: the TE response at the housing is a sum of mode terms that partly
    cancel (the mesh force pair), and the 1-DOF model's own round-off in it is ~4e-8 at 30 Hz (reordering its
    DOFs before eigh moves it by 3.8e-8; a direct solve differs by 4.2e-8); measured here 2.5e-8."""
    pt = build_rotor()
    rg = build_rotor(_rigid())
    M = rg.M.copy()
    for d in rg.housing_dofs[1:]:
        M[d, d] *= 1e12
    a, b = modal_solution(pt.M, pt.K), modal_solution(M, rg.K)
    assert np.sum(b.omega_rad_s == 0) == np.sum(a.omega_rad_s == 0) + 2
    np.testing.assert_allclose(b.f_hz[b.f_hz > 0], a.f_hz[a.f_hz > 0], rtol=1e-9)
    hp, hr = pt.points["housing.centre"], rg.points["housing.centre"]
    for fp, fr, rel in ((pt.te_force, rg.te_force, TE_REL), (concept_vector(pt, "c3"), concept_vector(rg, "c3"), 1e-9)):
        np.testing.assert_allclose(_modal_receptance(b, fr, hr, F_HZ), _modal_receptance(a, fp, hp, F_HZ), rtol=rel)


# ROSS 3.1.0 golden values of tests/test_rotor.py (the free 100 kg housing, bounce included), Hz
ROSS_MODES_HZ = {"housing bounce": 25.35, "drive-line torsion": 40.62, "gear-pair torsion": 192.30,
                 "shaft bending 1": 284.35, "shaft bending 2": 317.60, "mesh": 6927.0}


def test_rigid_model_with_rotations_constrained_reproduces_the_ross_golden_values():
    rg = build_rotor(_rigid())
    M, K, _ = _drop(rg, list(rg.housing_dofs[1:]))
    ms = modal_solution(M, K)
    f = ms.f_hz[ms.f_hz > 0]
    ours = dict(zip(list(ROSS_MODES_HZ)[:5], f[:5]))
    ours["mesh"] = ms.f_hz[np.argmin(np.abs(ms.f_hz - 6927))]
    for k, ref in ROSS_MODES_HZ.items():
        assert abs(ours[k] - ref) <= (0.05 if ref > 1000 else 0.005), (k, ours[k], ref)


def test_rigid_baseline_modes_move_and_are_labelled():
    """The free rigid housing rocks on the shafts at 4.48 Hz (about x) and 9.15 Hz (about y) and bounces at
    35.24 Hz (1-DOF: 25.35 Hz): pinned so a change to the assembly shows."""
    m = build_rotor(_rigid())
    ms = rotor_modes(m)
    lab = mode_labels(m, ms)
    f = ms.f_hz
    assert f[1:4] == pytest.approx([4.484, 9.154, 35.242], abs=2e-3)
    assert lab[1:4] == ["housing rocking about x", "housing rocking about y", "housing bounce"]


# ------------------------------------------------------------------------------------------------ statics
def _statics(model, torque_nm=10.0):
    """Static load: torque on the load, the motor held, the housing held; full x (held DOFs zero)."""
    held = [model.dof["motor"], *model.housing_dofs]
    keep = np.setdiff1d(np.arange(model.n_dof), held)
    f = np.zeros(model.n_dof)
    f[model.dof["load"]] = torque_nm
    x = np.zeros(model.n_dof)
    x[keep] = np.linalg.solve(model.K[np.ix_(keep, keep)], f[keep])
    return x


@pytest.mark.parametrize("lateral", ["clamped", "free"])
@pytest.mark.parametrize("model", ["point", "rigid"])
def test_bearing_reactions_are_the_housing_rows_of_k(lateral, model):
    """The reactions summed bearing by bearing equal the forces the assembled K puts on the held housing,
    -K[h, :] x, to 1e-12 of the largest bearing force."""
    m = build_rotor(RotorParams(conn_lateral=lateral, housing=replace(RIGID, model=model)))
    x = _statics(m)
    r = housing_reactions(m, x)
    scale = max(abs(v) for v in r.bearing_force_n.values())
    assert scale > 1.0
    np.testing.assert_allclose(r.generalised_n, -m.K[list(m.housing_dofs)] @ x, rtol=0, atol=1e-12 * scale)
    assert r.net_force_n == pytest.approx(sum(r.bearing_force_n.values()), abs=1e-12 * scale)


def test_stub_ends_released_the_housing_carries_exactly_the_mesh_couple():
    """No path to ground but the housing: the bearing forces sum to zero and their couple is the reaction
    torque F (R_g + R_p); about x they balance the mesh force pair at the gears' y (1e-9 of F)."""
    m = build_rotor(RotorParams(conn_lateral="free", housing=RIGID, gear_base_radius_m=0.05))
    p = m.params
    x = _statics(m)
    F = p.mesh_k_n_per_m * (m.mesh_c @ x)          # the mesh force, positive pressing the gear towards -z
    r = housing_reactions(m, x)
    assert abs(F) == pytest.approx(10.0 / p.gear_base_radius_m, rel=1e-9)     # the load torque / R_g
    assert abs(r.net_force_n) <= 1e-9 * abs(F)
    # pinion (driving shaft, x < 0) pushed to +F, gear (x > 0) to -F: sum x_b F_b = -F (R_g + R_p)
    assert r.couple_nm == pytest.approx(-F * (p.gear_base_radius_m + p.pinion_base_radius_m), rel=1e-9)
    y_c = m.housing_layout.centre_y_m
    y_p, y_g = m.node_x_m["driving"][7] - y_c, m.node_x_m["driven"][7] - y_c
    assert r.moment_x_nm == pytest.approx(F * y_p - F * y_g, rel=1e-9, abs=1e-9 * abs(F) * 0.1)
    # the point housing sees the same net force (zero) and nothing of the couple: it has no rotation
    mp = build_rotor(replace(p, housing=HousingParams()))
    rp = housing_reactions(mp, _statics(mp))
    assert abs(rp.net_force_n) <= 1e-9 * abs(F) and rp.generalised_n.shape == (1,)


# ------------------------------------------------------------------------------------------------ mounts
def _housing_modes(model, ms):
    """Indices of the modes with (almost) all their kinetic energy in the housing."""
    hd = list(model.housing_dofs)
    ke = (ms.phi[hd] * (model.M[np.ix_(hd, hd)] @ ms.phi[hd])).sum(axis=0)
    return np.flatnonzero(ke > 1 - 1e-9)


def test_housing_on_mounts_alone_rings_as_a_rigid_body_on_springs():
    """Bearings cut (K_b = K_btheta = 0): four feet k at (+-a, +-b) give bounce sqrt(4k/m), rocking about x
    sqrt(4 k b^2 / I_x) and about y sqrt(4 k a^2 / I_y), to 1e-9; the mount damping goes to these modes."""
    k, a, b = 2e6, 0.12, 0.09
    h = replace(RIGID, mount_k_n_per_m=k, mount_x_m=(-a, a, -a, a), mount_y_m=(-b, -b, b, b), mount_damping=0.03)
    m = build_rotor(RotorParams(bearing_k_n_per_m=0.0, bearing_tilt_k_nm_per_rad=0.0, housing=h))
    ms = rotor_modes(m)
    idx = _housing_modes(m, ms)
    ix, iy = box_inertias(100.0, h.length_x_m, h.length_y_m, h.length_z_m, h.body)
    want = np.sort(np.sqrt([4 * k / 100.0, 4 * k * b ** 2 / ix, 4 * k * a ** 2 / iy]))
    assert len(idx) == 3
    np.testing.assert_allclose(np.sort(ms.omega_rad_s[idx]), want, rtol=1e-9)
    assert np.all(ms.zeta[idx] == 0.03)
    others = np.setdiff1d(np.flatnonzero(ms.omega_rad_s > 0), idx)
    assert np.all(ms.zeta[others] == m.params.modal_damping)


def test_mounts_off_centre_couple_bounce_and_pitch_as_the_two_dof_closed_form():
    """Feet at y = -0.05 and +0.15 (two each side at x = +-a): bounce and rocking about x couple; the pair of
    frequencies solves det([[S0 - w^2 m, S1], [S1, S2 - w^2 I_x]]) = 0, S_n = sum k y^n (1e-9)."""
    k, a = 3e6, 0.1
    ys = (-0.05, -0.05, 0.15, 0.15)
    h = replace(RIGID, mount_k_n_per_m=k, mount_x_m=(-a, a, -a, a), mount_y_m=ys)
    m = build_rotor(RotorParams(bearing_k_n_per_m=0.0, bearing_tilt_k_nm_per_rad=0.0, housing=h))
    ms = rotor_modes(m)
    idx = _housing_modes(m, ms)
    mh, (ix, iy) = 100.0, box_inertias(100.0, h.length_x_m, h.length_y_m, h.length_z_m, h.body)
    s0, s1, s2 = (sum(k * y ** n for y in ys) for n in range(3))
    # (S0 - l m)(S2 - l I) - S1^2 = 0 -> m I l^2 - (S0 I + S2 m) l + S0 S2 - S1^2 = 0
    A, B, C = mh * ix, -(s0 * ix + s2 * mh), s0 * s2 - s1 ** 2
    lam = np.array([(-B - np.sqrt(B * B - 4 * A * C)) / (2 * A), (-B + np.sqrt(B * B - 4 * A * C)) / (2 * A)])
    want = np.sort(np.concatenate([np.sqrt(lam), [np.sqrt(4 * k * a ** 2 / iy)]]))
    np.testing.assert_allclose(np.sort(ms.omega_rad_s[idx]), want, rtol=1e-9)


# ------------------------------------------------------------------------------------------------ reciprocity
def test_housing_point_receptances_are_reciprocal():
    """Force at housing point i, displacement at point j, by a direct solve of (K - w^2 M + i w C) x = f (C the
    physical damping of the modal model): H_ij = H_ji to 1e-9, and the modal sum gives the same (1e-9)."""
    h = replace(RIGID, mount_k_n_per_m=5e6, cm_offset_x_m=0.02, cm_offset_y_m=-0.03)
    m = build_rotor(RotorParams(housing=h))
    ms = rotor_modes(m)
    C = damping_matrix(m.M, ms)
    names = ["housing.drv_out", "housing.dvn_in", "housing.centre", "housing.foot3"]
    P = np.stack([m.points[n] for n in names], axis=1)          # (N, 4): force and output shapes alike
    for f in (55.0, 320.0, 900.0):
        w = 2 * np.pi * f
        X = np.linalg.solve(m.K - w * w * m.M + 1j * w * C, P.astype(complex))
        H = P.T @ X
        np.testing.assert_allclose(H, H.T, rtol=1e-9, atol=0)
        modal = np.array([[_modal_receptance(ms, P[:, i], P[:, j], np.array([f]))[0] for i in range(4)]
                          for j in range(4)])
        np.testing.assert_allclose(modal, H, rtol=1e-9, atol=1e-9 * np.abs(H).max())
    assert abs(H[0, 1] - H[0, 2]) > 1e-3 * abs(H[0, 2])          # the points do read different numbers


def test_reaction_variant_pushes_on_the_housing_under_the_actuator():
    m = build_rotor(_rigid())
    f = concept_vector(m, "c3", "reaction")
    np.testing.assert_array_equal(f[list(m.housing_dofs)], -m.points["housing.dvn_out"][list(m.housing_dofs)])
    assert f[m.dof["c3"]] == 1.0


def test_modal_plant_reads_housing_points():
    """modal_plant's extra outputs take housing point names; at the centre of mass the rigid housing's point
    reads its bounce exactly, and above the driven Bout it differs."""
    mp = modal_plant(_rigid(), "c3", extra_outputs=("housing.centre", "housing.dvn_out"))
    H = mp.receptance(F_HZ)
    np.testing.assert_array_equal(H[:, 2], H[:, 0])
    assert np.all(np.abs(H[:, 3, 0] - H[:, 0, 0]) > 1e-3 * np.abs(H[:, 0, 0]))


def test_housing_page_quotes_the_models_numbers():
    """docs/housing.rst: the mode table, the levels at 500 Hz and the baseline inertia, to the printed digits."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "housing.rst").read_text(encoding="utf-8")
    rows = dict((k, (r, p)) for k, r, p in re.findall(r"^(housing \w+(?: about \w)?|drive-line torsion|gear-pair torsion|"
                                                      r"shaft bending 1)\s+(\d+\.\d+)\s+(\S+)$", text, re.M))
    assert len(rows) == 6
    for model, col in ((_rigid(), 0), (RotorParams(), 1)):
        m = build_rotor(model)
        ms = rotor_modes(m)
        lab = mode_labels(m, ms)
        f = {name: ms.f_hz[i] for i, name in enumerate(lab) if name.startswith("housing")}
        first = {k: next(i for i, x in enumerate(lab) if x.startswith(p))
                 for k, p in (("drive-line torsion", "torsion, drive line"), ("gear-pair torsion", "torsion, gear"),
                              ("shaft bending 1", "bending"))}
        f.update({k: ms.f_hz[i] for k, i in first.items()})
        for k, printed in rows.items():
            if printed[col] == "–":
                assert k not in f
                continue
            assert abs(float(printed[col]) - f[k]) <= 0.005, (k, printed[col], f[k])
    pts = ("housing.centre", "housing.dvn_out", "housing.foot1")
    levels = {}
    for model in (_rigid(), RotorParams()):
        H = modal_plant(model, "c3", extra_outputs=pts).receptance([500.0])[0, 2:, 0]
        levels[model.housing.model] = 20 * np.log10(np.abs(H) * 10e-6 * (2 * np.pi * 500.0) ** 2)
    assert abs(levels["point"][0] - levels["rigid"][0]) < 0.05
    flat = " ".join(text.split())
    for lv, printed in zip(levels["rigid"], ("−47.9 dB re 1 m/s² in both", "−41.4 dB with the rigid", "corner −27.8 dB")):
        assert printed in flat and abs(float(printed.split("−")[1].split()[0]) + lv) <= 0.05, (printed, lv)
    assert f"5 m a²/18 = {box_inertias(100.0, 0.2, 0.2, 0.2)[0]:.3f} kg m²" in flat


# ------------------------------------------------------------------------------------------------ scenario
def test_housing_section_reaches_the_model_and_round_trips(tmp_path):
    """[housing] is carried by the rotor (scn.rotor.housing is scn.housing); to_toml writes it back so that
    the scenario reloads equal; a mismatched foot list is one ScenarioError naming the key."""
    from avc.errors import ScenarioError
    from avc.scenario import load_scenario, to_toml

    scn = load_scenario(overrides=["housing.model=rigid", "housing.mount_k_n_per_m=1e6",
                                   "housing.mount_x_m=[-0.1, 0.1, 0.0]", "housing.mount_y_m=[-0.1, -0.1, 0.1]"])
    assert scn.housing is scn.rotor.housing and scn.housing.rigid and len(scn.housing.mount_x_m) == 3
    assert build_rotor(scn.rotor).n_dof == 77
    f = tmp_path / "s.toml"
    f.write_text(to_toml(scn))
    assert load_scenario(f) == scn
    with pytest.raises(ScenarioError, match="housing.mount_y_m"):
        load_scenario(overrides=["housing.mount_x_m=[0.1]"])


def test_bad_housing_values_exit_2_with_one_line(cli):
    for text, key in (("housing.model=box", "housing.model"), ("housing.length_x_m=0", "housing.length_x_m"),
                      ("housing.mount_k_n_per_m=10", "housing.mount_k_n_per_m")):
        r = cli("modes", "--set", text)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and key in r.stderr, (text, r.stderr)
