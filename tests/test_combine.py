"""Several actuators at once (avc/studies/combine.py): least-effort cancelling forces against closed forms."""
import json

import numpy as np
import pytest

from avc.studies.combine import (COMBINABLE, combine_study, min_effort_forces, parse_combine, ranges, stack_drive,
                         stack_power_weight)
from avc.errors import InputError
from avc.studies.frequency import RotorFRF, concept_study
from plant.modal import damping_matrix
from plant.piezo import piezo_drive
from plant.rotor import concept_vector

F_HZ = np.linspace(100.0, 1000.0, 181)
COMBOS = [("c3", "c4"), ("c1_force", "c3"), ("c1_force", "c3", "c4"), ("c1_torque", "c4")]


@pytest.fixture(scope="module")
def c34(baseline):
    return combine_study(baseline, "c3+c4", "force", f_hz=F_HZ)


def _null(h):
    """A null-space vector of the 1 x 2 row H at each frequency: H n = 0."""
    return np.column_stack([h[:, 1], -h[:, 0]])


@pytest.mark.parametrize("combo", COMBOS)
@pytest.mark.parametrize("effort", ["force", "power"])
def test_combined_forces_cancel_the_housing_response(baseline, combo, effort):
    if effort == "power" and combo == ("c1_torque", "c4"):
        effort = "force"
    r = combine_study(baseline, combo, effort, f_hz=F_HZ)
    resid = np.abs(r.y_te_m + np.sum(r.h_m_per_n * r.force_n, axis=1))
    assert np.all(resid < 1e-10 * np.abs(r.y_te_m)), (resid / np.abs(r.y_te_m)).max()


def test_cancellation_by_a_direct_damped_solve(baseline):
    """Independent of the modal sum: (K - w^2 M + i w C) x = TE + sum_j f_j F_j leaves the housing still."""
    r = combine_study(baseline, "c1_force+c3+c4", "power", f_hz=F_HZ)
    pl = RotorFRF.build(baseline.rotor)
    C = damping_matrix(pl.model.M, pl.modes)
    vecs = [concept_vector(pl.model, c) for c in r.concepts]
    hd = pl.model.dof["housing"]
    for i in (10, 80, 150):
        w = 2 * np.pi * r.f_hz[i]
        Z = pl.model.K - w * w * pl.model.M + 1j * w * C
        x_te = np.linalg.solve(Z, pl.model.te_force * r.te_m)
        load = pl.model.te_force * r.te_m + sum(v * r.force_n[i, j] for j, v in enumerate(vecs))
        x = np.linalg.solve(Z, load)
        assert abs(x[hd]) < 1e-6 * abs(x_te[hd])
        # the actuator-coordinate displacement of the forces alone (no TE), from the same solve
        x_f = np.linalg.solve(Z, load - pl.model.te_force * r.te_m)
        np.testing.assert_allclose([v @ x_f for v in vecs], r.x_r_m[i], rtol=1e-6)
        for j, c in enumerate(r.concepts):
            if c in r.stacks:
                np.testing.assert_allclose(r.stacks[c]["te_stroke_m"][i], abs(vecs[j] @ x_te), rtol=1e-6)


def test_receptances_and_alone_forces_match_the_concept_study(baseline):
    """H_j = -y_TE / F_j,alone (Eq. 13, an independent code path); torques carried as T/R_g."""
    st = concept_study(baseline, 100.0, 1000.0, 181, concepts=("c1_torque", "c1_force", "c3", "c4"))
    for combo in (("c1_torque", "c3", "c4"), ("c1_force", "c4")):
        r = combine_study(baseline, combo, f_hz=F_HZ)
        for j, c in enumerate(combo):
            np.testing.assert_allclose(np.abs(r.alone_force_n[:, j]), st.force_n(c), rtol=1e-12)
            np.testing.assert_allclose(r.h_m_per_n[:, j], -r.y_te_m / r.alone_force_n[:, j], rtol=1e-10)
    np.testing.assert_allclose(r.y_te_m, st.h_hte["baseline"] * st.te_m, rtol=1e-12)


def test_minimum_norm_is_orthogonal_to_the_null_space_and_beats_every_single(c34):
    F, h = c34.force_n, c34.h_m_per_n
    n = _null(h)
    assert np.max(np.abs(np.sum(h * n, axis=1)) / (np.abs(h[:, 0]) * np.abs(h[:, 1]))) < 1e-12
    # n^H F = 0, i.e. F is proportional to H^H
    ortho = np.abs(np.sum(np.conj(n) * F, axis=1)) / (np.linalg.norm(n, axis=1) * np.linalg.norm(F, axis=1))
    assert ortho.max() < 1e-12
    ratio = F / np.conj(h)
    np.testing.assert_allclose(ratio[:, 0], ratio[:, 1], rtol=1e-12)
    # |F|_2 <= min_j |F_j alone| at every point (one sensor): |y|/sqrt(sum|H|^2) <= |y|/max|H|
    assert np.all(c34.norm2_force_n <= np.min(np.abs(c34.alone_force_n), axis=1) * (1 + 1e-12))
    np.testing.assert_allclose(c34.norm2_force_n, np.abs(c34.y_te_m) / np.linalg.norm(h, axis=1), rtol=1e-12)
    # ... and the sum of magnitudes never beats the best single (|y| <= max|H| sum|F_j|)
    assert np.all(c34.sum_force_n >= c34.best_single_force_n * (1 - 1e-12))
    s = c34.summary()
    assert s["norm2_force_db"]["frac_beats"] == 1.0 and s["sum_force_db"]["frac_beats"] == 0.0


@pytest.mark.parametrize("combo,weights", [(("c3", "c4"), (1.0, 7.5)), (("c1_force", "c3", "c4"), (2.0, 0.3, 40.0))])
def test_fixed_ratio_weights_give_the_closed_form(baseline, combo, weights):
    r = combine_study(baseline, combo, weights=weights, f_hz=F_HZ)
    h, y, w = r.h_m_per_n, r.y_te_m, np.asarray(weights)
    den = np.sum(np.abs(h) ** 2 / w, axis=1)
    closed = -(np.conj(h) / w) * (y / den)[:, None]
    np.testing.assert_allclose(r.force_n, closed, rtol=1e-11, atol=0)
    assert r.effort == "custom"
    # the weights only matter by their ratio
    r2 = combine_study(baseline, combo, weights=tuple(1e3 * x for x in weights), f_hz=F_HZ)
    np.testing.assert_allclose(r2.force_n, r.force_n, rtol=1e-12)


@pytest.mark.parametrize("heavy", [0, 1])
def test_huge_weight_tends_to_the_other_single_concept(baseline, heavy):
    w = [1.0, 1.0]
    w[heavy] = 1e12
    r = combine_study(baseline, "c3+c4", weights=tuple(w), f_hz=F_HZ)
    light = 1 - heavy
    np.testing.assert_allclose(r.force_n[:, light], r.alone_force_n[:, light], rtol=1e-6)
    assert np.all(np.abs(r.force_n[:, heavy]) < 1e-6 * np.abs(r.alone_force_n[:, light]))


def test_power_split_minimises_the_weighted_effort_along_the_null_space(baseline):
    r = combine_study(baseline, "c3+c4", "power", f_hz=F_HZ)
    n = _null(r.h_m_per_n)
    J0 = r.effort_value
    rng = np.random.default_rng(11)
    for _ in range(20):
        scale = np.linalg.norm(r.force_n, axis=1) / np.linalg.norm(n, axis=1)
        t = scale * (rng.normal(size=len(F_HZ)) + 1j * rng.normal(size=len(F_HZ))) * 10.0 ** rng.uniform(-4, 0)
        Fp = r.force_n + t[:, None] * n
        # still cancelling
        assert np.all(np.abs(r.y_te_m + np.sum(r.h_m_per_n * Fp, axis=1)) < 1e-10 * np.abs(r.y_te_m))
        J = np.sum(r.weights * np.abs(Fp) ** 2, axis=1)
        # the growth is exactly |t|^2 n^H W n (the cross term vanishes at the optimum)
        grow = np.abs(t) ** 2 * np.sum(r.weights * np.abs(n) ** 2, axis=1)
        assert np.all(J >= J0)
        np.testing.assert_allclose(J - J0, grow, rtol=1e-6, atol=1e-12 * J0.max())
    # the power weights are Eq. 19 per N^2: the optimum's paper-style powers are w_j |F_j|^2 ...
    for j, c in enumerate(r.concepts):
        np.testing.assert_allclose(r.stacks[c]["power_own_va"], r.weights[:, j] * np.abs(r.force_n[:, j]) ** 2,
                                   rtol=1e-12)
    # ... so the paper-style total never exceeds the best single stack's power (a theorem)
    assert np.all(r.sum_power_own_va <= r.best_single_power_va * (1 + 1e-12))


def test_power_weight_is_eq19_per_newton_squared(baseline, c34):
    w = 2 * np.pi * F_HZ
    for j, c in enumerate(("c3", "c4")):
        hrr = c34.h_rr_m_per_n[:, j, j]
        pd = piezo_drive(w, np.full(len(w), 3.0 + 4.0j), hrr, baseline.piezo)
        np.testing.assert_allclose(stack_power_weight(w, hrr, baseline.piezo) * 25.0, pd.power_va, rtol=1e-12)


def test_non_stack_counts_by_force_at_the_mean_stack_weight(baseline):
    r = combine_study(baseline, "c1_force+c3+c4", "power", f_hz=F_HZ)
    np.testing.assert_allclose(r.weights[:, 0], 0.5 * (r.weights[:, 1] + r.weights[:, 2]), rtol=1e-14)
    assert "non-stack" in r.weights_rule
    # the stack columns are the same Eq.-19 weights as for c3+c4
    r34 = combine_study(baseline, "c3+c4", "power", f_hz=F_HZ)
    np.testing.assert_allclose(r.weights[:, 1:], r34.weights, rtol=1e-14)


def test_full_voltage_reduces_to_the_single_actuator_formula(baseline, c34):
    """V = (F_j + K_p x_r,j)/(K_p d33), I and W with x_r of all forces; with the other force zero they are
    gear_rotor.md §7's F_r(1 + K_p H_rr)/(K_p d33), I = Y V, W_A = |V|^2 |Y|/2."""
    w = 2 * np.pi * F_HZ
    hrr = c34.h_rr_m_per_n
    F = np.column_stack([c34.force_n[:, 0], np.zeros(len(w))])
    x_r = np.einsum("fjk,fk->fj", hrr, F)
    v, i, p = stack_drive(w, F[:, 0], x_r[:, 0], baseline.piezo)
    pd = piezo_drive(w, F[:, 0], hrr[:, 0, 0], baseline.piezo)
    np.testing.assert_allclose(v, pd.voltage_v, rtol=1e-12)
    np.testing.assert_allclose(i, pd.current_a, rtol=1e-12)
    np.testing.assert_allclose(p, pd.power_va, rtol=1e-12)
    kp, d = baseline.piezo.stiffness_n_per_m, baseline.piezo.d33_m_per_v
    np.testing.assert_allclose(v, F[:, 0] * (1 + kp * hrr[:, 0, 0]) / (kp * d), rtol=1e-12)
    # the study's full voltage uses the cross receptance: x_r,3 = H_33 F_3 + H_34 F_4
    x3 = hrr[:, 0, 0] * c34.force_n[:, 0] + hrr[:, 0, 1] * c34.force_n[:, 1]
    np.testing.assert_allclose(c34.stacks["c3"]["voltage_v"], (c34.force_n[:, 0] + kp * x3) / (kp * d), rtol=1e-12)
    # reciprocity of the cross receptances, and they are not negligible here
    np.testing.assert_allclose(hrr[:, 0, 1], hrr[:, 1, 0], rtol=1e-12)
    assert np.max(np.abs(hrr[:, 0, 1]) / np.abs(hrr[:, 0, 0])) > 0.1


def test_huge_weight_gives_the_alone_stack_drive(baseline):
    r = combine_study(baseline, "c3+c4", weights=(1e12, 1.0), f_hz=F_HZ)
    np.testing.assert_allclose(r.stacks["c4"]["power_va"], r.stacks["c4"]["alone_power_va"], rtol=1e-5)


def test_min_effort_forces_general_form_two_sensors():
    """The matrix form also solves m sensors: H F = -y and F = W^-1 H^H lambda."""
    rng = np.random.default_rng(3)
    h = rng.normal(size=(4, 2, 3)) + 1j * rng.normal(size=(4, 2, 3))
    y = rng.normal(size=(4, 2)) + 1j * rng.normal(size=(4, 2))
    w = rng.uniform(0.5, 3.0, size=(4, 3))
    F = min_effort_forces(h, y, w)
    np.testing.assert_allclose(np.einsum("fsn,fn->fs", h, F), -y, atol=1e-12)
    # stationarity: W F lies in the row space of H^H -> orthogonal to the null space of H
    for k in range(4):
        null = np.linalg.svd(h[k])[2][2:].conj().T      # (3, 1)
        assert abs(null[:, 0].conj() @ (w[k] * F[k])) < 1e-12


def test_ranges():
    f = np.arange(6.0)
    assert ranges(f, [False, True, True, False, True, True]) == [[1.0, 2.0], [4.0, 5.0]]
    assert ranges(f, [True] * 6) == [[0.0, 5.0]] and ranges(f, [False] * 6) == []


@pytest.mark.parametrize("spec,msg", [("c3", "got 1"), ("c3+c3", "duplicate"), ("c2+c3", "76-DOF"),
                                      ("c3+c9", "unknown concept 'c9'"), ("c1_force+c1_torque+c3+c4", "got 4")])
def test_parse_combine_refuses(spec, msg):
    with pytest.raises(InputError, match=msg) as e:
        parse_combine(spec)
    assert str(e.value).startswith("concepts: ") and e.value.parameter == "concepts"
    assert all(c in str(e.value) for c in COMBINABLE)


def test_bad_effort_and_weights(baseline):
    with pytest.raises(InputError, match="^effort: expected one of force, power"):
        combine_study(baseline, "c3+c4", "volts", f_hz=F_HZ)
    with pytest.raises(InputError, match="no piezo stack"):
        combine_study(baseline, "c1_force+c1_torque", "power", f_hz=F_HZ)
    for bad in ((1.0,), (1.0, -2.0), (1.0, np.nan)):
        with pytest.raises(InputError, match="weights"):
            combine_study(baseline, "c3+c4", weights=bad, f_hz=F_HZ)


def test_to_json_is_plain(c34):
    s = c34.to_json()
    back = json.loads(s)
    assert back == json.loads(json.dumps(c34.to_dict(), allow_nan=False))
    np.testing.assert_allclose(back["totals"]["sum_force_n"], c34.sum_force_n, rtol=1e-15)
    assert set(back["stacks"]) == {"c3", "c4"} and back["summary"]["sum_force_db"]["frac_beats"] == 0.0


def test_cli_json_text_out_and_bad_input(cli, tmp_path):
    p = cli("concepts", "--combine", "c3+c4", "--effort", "power", "--points", "91", "--json")
    assert p.returncode == 0, p.stderr
    js = json.loads(p.stdout)
    cj = js["combine"]
    assert cj["concepts"] == ["c3", "c4"] and cj["effort"] == "power" and len(cj["f_hz"]) == 91
    F = np.array([cj["forces"][c]["force_n"] for c in ("c3", "c4")])
    np.testing.assert_allclose(cj["totals"]["sum_force_n"], F.sum(axis=0), rtol=1e-12)
    p = cli("concepts", "--combine", "c1_force+c3+c4", "--points", "91", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert "c1_force+c3+c4 together" in p.stdout and "total force sum|F_j|: lower over 0 %" in p.stdout
    rows = [ln for ln in p.stdout.splitlines() if ln[:8].strip().replace(".", "").isdigit()]
    assert len(rows) == 10
    for name in ("combine.json", "combine.csv", "combine.png"):
        assert (tmp_path / name).stat().st_size > 0
    header = (tmp_path / "combine.csv").read_text().splitlines()[0].split(",")
    assert {"c1_force_force_n", "c3_power_va", "sum_power_va", "ratio_power_db"} <= set(header)
    for args, word in ((["--combine", "c2+c3"], "--combine"), (["--combine", "c3"], "--combine"),
                       (["--combine", "c3+c3"], "--combine"), (["--combine", "c3+c4", "--effort", "x"], "--effort"),
                       (["--effort", "power"], "--effort")):
        p = cli("concepts", *args, "--points", "11")
        assert p.returncode == 2, (args, p.stderr)
        err = p.stderr.strip().splitlines()
        assert len(err) == 1 and word in err[0] and "Traceback" not in p.stderr
