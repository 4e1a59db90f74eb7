"""ZOH discretisation of the modal plant: against scipy / python-control and the continuous FRF."""
import control
import numpy as np
import pytest
from scipy.signal import cont2discrete

from plant.discrete import discretize, synthetic_plant, zoh_mode
from plant.modal import ModalPlant, state_space

FS = 20_000.0


def _continuous_acc_ss(p: ModalPlant):
    """Continuous modal state space with acceleration outputs c (-W^2 q - 2ZW q' + b u)."""
    n = p.n_modes
    W, Z = np.diag(p.omega_rad_s), np.diag(p.zeta)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-W @ W, -2 * Z @ W]])
    B = np.vstack([np.zeros_like(p.b_modal), p.b_modal])
    C = p.c_disp @ np.hstack([-W @ W, -2 * Z @ W])
    D = p.c_disp @ p.b_modal
    return A, B, C, D


def _rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.mark.parametrize("seed", [0, 1])
def test_zoh_equals_scipy_cont2discrete(seed):
    p = synthetic_plant(n_modes=5, f_max_hz=6000.0, seed=seed)
    d = discretize(p, FS)
    # displacement outputs
    sysc = state_space(p)
    Ad, Bd, Cd, Dd, _ = cont2discrete((sysc.A, sysc.B, sysc.C, sysc.D), 1 / FS, method="zoh")
    A, B, C, D = d.state_space_matrices("disp")
    for mine, ref in ((A, Ad), (B, Bd), (C, Cd)):
        assert _rel(mine, ref) < 1e-9
    assert np.max(np.abs(D - Dd)) < 1e-12
    # acceleration outputs (direct feedthrough)
    Ac, Bc, Cc, Dc = _continuous_acc_ss(p)
    Ad, Bd, Cd, Dd, _ = cont2discrete((Ac, Bc, Cc, Dc), 1 / FS, method="zoh")
    A, B, C, D = d.state_space_matrices("acc")
    for mine, ref in ((A, Ad), (B, Bd), (C, Cd), (D, Dd)):
        assert _rel(mine, ref) < 1e-9


def test_zoh_equals_control_c2d_and_its_frequency_response():
    p = synthetic_plant(n_modes=4, f_max_hz=3000.0, seed=3)
    d = discretize(p, FS)
    sysd = control.c2d(state_space(p), 1 / FS, method="zoh")
    A, B, C, D = d.state_space_matrices("disp")
    assert _rel(A, sysd.A) < 1e-9 and _rel(B, sysd.B) < 1e-9 and _rel(C, sysd.C) < 1e-9
    f = np.linspace(10.0, 9000.0, 37)
    ref = control.frequency_response(sysd, 2 * np.pi * f).complex  # (n_out, n_in, n_f)
    mine = d.frequency_response(f, "disp")
    assert _rel(mine, np.moveaxis(ref, -1, 0)) < 1e-9


def test_rigid_mode_is_a_double_integrator():
    T = 1 / FS
    assert zoh_mode(0.0, 0.0, T) == (1.0, T, 0.0, 1.0, T * T / 2, T)


def test_discrete_frf_matches_continuous_via_zoh_aliasing_sum():
    """H_d(e^{jwT}) = sum_k H(j w_k) (1 - e^{-j w_k T})/(j w_k T), w_k = w + k ws (exact for ZOH).

    Below fs/4 the k = 0 term dominates; the alias sum is truncated at |k| <= 4000 (the terms fall
    as 1/k^3 for a displacement output), so the agreement is to ~1e-7 relative."""
    p = synthetic_plant(n_modes=4, f_max_hz=3000.0, rigid=False, seed=2)
    d = discretize(p, FS)
    f = np.linspace(50.0, FS / 4, 25)
    hd = d.frequency_response(f, "disp")
    ws = 2 * np.pi * FS
    k = np.arange(-4000, 4001)
    wk = 2 * np.pi * f[:, None] + k[None, :] * ws  # (n_f, n_k)
    zoh = (1 - np.exp(-1j * wk / FS)) / (1j * wk / FS)
    hk = p.receptance(wk.ravel() / (2 * np.pi)).reshape(len(f), len(k), 2, 2)
    h_alias = np.einsum("fkoi,fk->foi", hk, zoh)
    assert _rel(hd, h_alias) < 1e-6
    # and the plain continuous FRF times the ZOH factor is within a few per cent below fs/4
    hc = p.receptance(f) * ((1 - np.exp(-2j * np.pi * f / FS)) / (2j * np.pi * f / FS))[:, None, None]
    rel = np.abs(hd - hc) / np.abs(hc)
    assert np.max(rel) < 0.15  # aliasing of a 1/w^2 FRF at fs/4: (1/3)^2-ish, stated bound


def test_truncation_with_static_correction():
    p = synthetic_plant(n_modes=6, f_max_hz=8000.0, f_min_hz=200.0, rigid=False, seed=5)
    full = discretize(p, FS)
    cut = discretize(p, FS, cutoff_hz=2500.0)
    bare = discretize(p, FS, cutoff_hz=2500.0, static_correction=False)
    assert cut.n_dropped == int(np.sum(p.omega_rad_s >= 2 * np.pi * 2500.0)) > 0
    f = np.linspace(20.0, 400.0, 10)
    h_full = full.frequency_response(f, "disp")
    err_c = np.abs(cut.frequency_response(f, "disp") - h_full).max()
    err_b = np.abs(bare.frequency_response(f, "disp") - h_full).max()
    # the dropped modes are quasi-static below 400 Hz: the correction removes all but their
    # dynamic part O((f/f_i)^2) and the ZOH half-sample lag of the sampled mode, O(w T / 2),
    # which an instantaneous feedthrough cannot have
    f_drop = p.omega_rad_s[p.omega_rad_s >= 2 * np.pi * 2500.0].min() / 2 / np.pi
    bound = (400.0 / f_drop) ** 2 + np.pi * 400.0 / FS
    assert err_c < 1.5 * bound * err_b
    assert err_c < 0.1 * err_b
    # acceleration: truncation keeps only the retained modes (no static correction there)
    assert np.allclose(cut.d_acc, p.c_disp[:, :cut.n_modes] @ p.b_modal[:cut.n_modes], rtol=1e-14)


def test_bad_input_is_rejected():
    p = synthetic_plant()
    with pytest.raises(ValueError, match="fs_hz"):
        discretize(p, 0.0)
    with pytest.raises(ValueError, match="cutoff_hz"):
        discretize(p, FS, cutoff_hz=-1.0)
    bad = ModalPlant(p.omega_rad_s, p.zeta, p.b_modal * np.nan, p.c_disp)
    with pytest.raises(ValueError, match="b_modal"):
        discretize(bad, FS)


# ---------------------------------------------------------------- excitation (plant/excitation.py)

def test_mesh_phase_constant_speed_and_rpm_edge():
    from plant.excitation import mesh_excitation, reference_signals

    e1 = mesh_excitation(FS, 0.1, rpm=300.0 * 60 / 27)  # 300 Hz mesh with z = 27
    e2 = mesh_excitation(FS, 0.1, mesh_hz=300.0)
    t = np.arange(2000) / FS
    assert np.max(np.abs(e1.mesh_phase_rad - 2 * np.pi * 300.0 * t)) < 1e-9
    assert np.max(np.abs(e1.te_m - e2.te_m)) < 1e-15 and np.max(np.abs(e1.te_m - 10e-6 * np.cos(2 * np.pi * 300 * t))) < 1e-15
    c, s = reference_signals(e2, [1, 2])
    assert np.max(np.abs(c[1] - np.cos(2 * 2 * np.pi * 300.0 * t))) < 1e-9
    assert e1.constant_speed


def test_run_up_phase_derivative_is_the_mesh_frequency():
    from plant.excitation import mesh_excitation

    e = mesh_excitation(FS, 0.5, rpm=(222.0, 2222.0), te_amp_m=(10e-6, 2e-6), te_phase_rad=(0.0, 0.5))
    dphi = np.diff(e.mesh_phase_rad) * FS / (2 * np.pi)
    mid = 0.5 * (e.mesh_hz[1:] + e.mesh_hz[:-1])
    assert np.max(np.abs(dphi - mid)) < 1e-6
    assert abs(e.mesh_hz[0] - 27 * 222.0 / 60) < 1e-9 and abs(e.mesh_hz[-1] - 27 * 2222.0 / 60) < 1.0
    k = 1234
    ref = 10e-6 * np.cos(e.mesh_phase_rad[k]) + 2e-6 * np.cos(2 * e.mesh_phase_rad[k] + 0.5)
    assert abs(e.te_m[k] - ref) < 1e-18
    assert not e.constant_speed


def test_noise_at_snr_is_seeded_and_scaled():
    from plant.excitation import noise_at_snr

    a = noise_at_snr(2.0, 10.0, 200_000, seed=5)
    b = noise_at_snr(2.0, 10.0, 200_000, seed=5)
    assert np.array_equal(a, b)
    assert abs(np.mean(a ** 2) / 0.2 - 1) < 0.01  # 1 % for 2e5 samples (std 0.3 %)
    assert not np.any(noise_at_snr(2.0, float("inf"), 10, seed=1))
    with pytest.raises(ValueError, match="snr_db"):
        noise_at_snr(1.0, float("nan"), 10, seed=1)


@pytest.mark.parametrize("kw,match", [(dict(rpm=None, mesh_hz=None), "exactly one"), (dict(mesh_hz=-3.0), "speed"),
                                      (dict(mesh_hz=300.0, teeth=0), "teeth"),
                                      (dict(mesh_hz=300.0, te_amp_m=(1e-6, 1e-6), te_phase_rad=(0.0,)), "same length")])
def test_excitation_bad_input(kw, match):
    from plant.excitation import mesh_excitation

    with pytest.raises(ValueError, match=match):
        mesh_excitation(FS, 0.1, **kw)
