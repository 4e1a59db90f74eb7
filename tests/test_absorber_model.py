"""3-DOF gear pair + internal-resonance absorber (plant.absorber): closed forms, invariants and
independent references (absorber.md (a), (b), (e))."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from avc.reference import absorber_rk4_reference, rhs_eq2_reference, rhs_paper_reference
from plant import _absorber_kernels as K
from plant import absorber as A

P0 = A.AbsorberParams()
TV = P0.with_(k1_n_per_m=3.121e7, e1_m=10e-6)      # time-varying mesh + transmission error


# ---- design constants against the paper and the spec ------------------------------------------
def test_omega1_k_c_against_paper():
    # spec (d) 2: Table 1's k0 = 6.89e4 N/mm gives ω1 = 3.40198e4 rad/s (paper prints 3.4026e4)
    w1 = A.omega1_rad_s(P0)
    assert w1 == pytest.approx(3.40198e4, rel=2e-5)
    assert w1 == pytest.approx(3.4026e4, rel=3e-4)
    assert A.omega1_rad_s(P0, 6.67e7) == pytest.approx(3.3472e4, rel=2e-5)
    # Eq. (51): k = m ω1^2 = 2.32e4 N/mm (paper, 3 digits)
    assert A.tuned_k_n_per_m(P0) == pytest.approx(2.32e7, rel=3e-3)
    # c = 2 m ω2 ξ2 = 9.5 N s/m for ξ2 = 0.007 (paper, 2 digits)
    assert A.c_for_xi2(P0, 0.007) == pytest.approx(9.5, rel=6e-3)
    mc = A.modal_constants(P0, "paper")
    assert mc["mbar"] == pytest.approx(0.29774, rel=1e-4)
    assert mc["mu"] == pytest.approx(0.015674, rel=3e-4)
    assert mc["kappa"] == pytest.approx(0.2188, rel=5e-4)
    assert mc["kappa_phys_rad_s"] == pytest.approx(148.9, rel=1e-3)
    mc2 = A.modal_constants(P0, "eq2")
    assert mc2["kappa"] == pytest.approx(0.1194, rel=5e-4)
    assert mc2["kappa_phys_rad_s"] == pytest.approx(81.2, rel=1e-3)
    assert mc["kappa"] / mc2["kappa"] == pytest.approx(1.0 / math.sqrt(mc["mbar"]), rel=1e-12)
    assert mc["omega_clamped_pinion_rad_s"] == pytest.approx(18.56e3, rel=1e-3)


def test_base_radii_25deg():
    assert P0.rp_m == pytest.approx(22.658e-3, abs=1e-6)
    assert P0.rg_m == pytest.approx(33.987e-3, abs=1e-6)


def test_params_validation():
    with pytest.raises(ValueError, match="m_kg"):
        P0.with_(m_kg=-1.0)
    with pytest.raises(ValueError, match="k0_n_per_m"):
        P0.with_(k0_n_per_m=float("nan"))
    with pytest.raises(ValueError, match="k1_n_per_m"):
        P0.with_(k1_n_per_m=1e8)


# ---- kernel against the plain-Python reference and against scipy ----------------------------------
@pytest.mark.parametrize("model", ["eq2", "paper"])
@pytest.mark.parametrize("locked", [False, True])
def test_kernel_matches_python_reference(model, locked):
    pv = A.param_vector(TV, model=model, locked=locked)
    y0 = A.initial_state(TV, "unloaded", model=model, locked=locked)
    h = A.step_size(TV)[0]
    _, ys, _, _ = K.rk4(y0, 0.0, h, 200, 1, pv, 0 if model == "eq2" else 1)
    yr = absorber_rk4_reference(y0, 0.0, h, 200, pv, model)
    scale = np.max(np.abs(yr), axis=0)
    scale[scale == 0] = 1.0
    assert np.max(np.abs(ys - yr) / scale) < 1e-12


def test_kernel_matches_reference_prescribed_and_pulse():
    for kw in ({"drive": "prescribed", "w_ref_rad_s": 0.0, "t_ramp_s": 1e-4},
               {"w_ref_rad_s": 0.0, "pulse_n_m": 117.0, "pulse_end_s": 1e-4}):
        pv = A.param_vector(TV, **kw)
        y0 = np.zeros(6)
        _, ys, _, _ = K.rk4(y0, 0.0, 1e-6, 200, 1, pv, 0)
        yr = absorber_rk4_reference(y0, 0.0, 1e-6, 200, pv)
        scale = np.max(np.abs(yr), axis=0)
        scale[scale == 0] = 1.0
        assert np.max(np.abs(ys - yr) / scale) < 1e-12


@pytest.mark.parametrize("model", ["eq2", "paper"])
def test_kernel_against_solve_ivp(model):
    t_end = 2e-3
    y0 = A.initial_state(TV, "unloaded", model=model)
    res = A.simulate(TV, t_end, model=model, y0=y0, h_s=2.5e-7, save_every=100)
    pv = res.pv
    f = rhs_eq2_reference if model == "eq2" else rhs_paper_reference
    sol = solve_ivp(lambda t, y: f(t, y, pv), (0.0, res.t_s[-1]), y0, method="DOP853",
                    rtol=1e-12, atol=1e-20, t_eval=res.t_s)
    scale = np.max(np.abs(sol.y.T), axis=0)
    err = np.max(np.abs(res.y - sol.y.T) / scale)
    assert err < 1e-6


def test_step_refinement_rk4_order():
    ratio, e1, e2 = A.convergence_ratio(TV, 2e-3, 4e-6, y0=A.initial_state(TV, "unloaded"))
    assert 14.0 < ratio < 18.0
    assert e2 < e1


def test_step_size_resolves_highest_frequency():
    h, w_max = A.step_size(TV)
    assert w_max == pytest.approx(A.omega1_rad_s(TV, TV.k0_n_per_m + TV.k1_n_per_m) + 16000.0, rel=1e-12)
    assert h == pytest.approx(2 * math.pi / (128 * w_max), rel=1e-12)
    assert 5e-7 < h < 1.1e-6


# ---- invariants ---------------------------------------------------------------------------------
def test_energy_conserved_undamped_constant_km():
    q = P0.with_(cm_n_s_per_m=0.0, c_n_s_per_m=0.0)
    r = A.simulate(q, 0.05, y0=A.initial_state(q, "unloaded"))
    H = A.energy(q, r.t_s, r.y)
    e_vib = 0.5 * q.k0_n_per_m * A.static_offsets(q)[1] ** 2
    assert np.ptp(H) / e_vib < 1e-4
    # and damping does dissipate it (the check can fail)
    qd = q.with_(c_n_s_per_m=9.5)
    rd = A.simulate(qd, 0.05, y0=A.initial_state(qd, "unloaded"))
    Hd = A.energy(qd, rd.t_s, rd.y)
    assert Hd[-1] < Hd[0] - 1e-3 * e_vib


def test_angular_momentum_conserved_with_damping_and_km_t():
    r = A.simulate(TV, 0.05, y0=A.initial_state(TV, "unloaded"))
    L = A.angular_momentum(TV, r.y)
    assert np.ptp(L) / abs(L[0]) < 1e-10
    # unbalanced torque: dL/dt = (Rg/Rp) Tp − Tg exactly
    tp = 1.1 * TV.tp_balanced_n_m
    r2 = A.simulate(TV, 0.01, y0=A.initial_state(TV, "unloaded"), tp_n_m=tp)
    L2 = A.angular_momentum(TV, r2.y)
    slope = (TV.rg_m / TV.rp_m) * tp - TV.tg_n_m
    assert np.max(np.abs(L2 - L2[0] - slope * r2.t_s)) < 1e-10 * abs(L2[0])


def test_static_offsets_hold():
    xs, ds = A.static_offsets(P0)
    w = P0.omega_g_rad_s
    assert xs == pytest.approx(P0.m_kg * P0.r_m * w ** 2 / (P0.k_n_per_m - P0.m_kg * w ** 2), rel=1e-14)
    assert ds == pytest.approx(P0.tg_n_m / (P0.rg_m * P0.k0_n_per_m), rel=1e-14)
    for model in ("eq2", "paper"):
        q = P0.with_(cm_n_s_per_m=0.0, c_n_s_per_m=0.0)
        r = A.simulate(q, 0.01, model=model)          # starts at the static state
        xi = 2 if model == "eq2" else 1
        # the static state is an equilibrium: nothing moves (to 1e-9 of the offsets)
        assert np.max(np.abs(r.delta_m - ds)) < 1e-9 * ds
        assert np.max(np.abs(r.y[:, xi] - xs)) < 1e-9 * xs


def test_linear_frequencies_locked_and_split_pair():
    q = P0.with_(cm_n_s_per_m=0.0, c_n_s_per_m=0.0)
    w_lock = A.linear_frequencies(q, locked=True)
    assert w_lock[0] == pytest.approx(A.omega1_rad_s(q), rel=1e-14)
    ev = A.linearised_eigenvalues(q, locked=True)
    wj = np.sort(np.abs(ev.imag))[-1]
    assert wj == pytest.approx(w_lock[0], rel=1e-9)
    pair = A.linear_frequencies(q)
    evf = np.sort(np.abs(A.linearised_eigenvalues(q).imag))
    assert evf[2] == pytest.approx(pair[0], rel=1e-9)
    assert evf[4] == pytest.approx(pair[1], rel=1e-9)
    assert pair[0] < A.omega1_rad_s(q) < pair[1]
    # the split (tuned, k ~ m ω1^2) is about 2 κ_phys of the eq2 model, smaller than the paper's
    split = pair[1] - pair[0]
    assert split == pytest.approx(2 * A.modal_constants(q, "eq2")["kappa_phys_rad_s"], rel=0.05)
    evp = np.sort(np.abs(A.linearised_eigenvalues(q, model="paper").imag))
    assert (evp[2] - evp[0]) / split == pytest.approx(1 / math.sqrt(q.mbar), rel=0.05)


def test_locked_free_vibration_frequency_from_simulation():
    q = P0.with_(cm_n_s_per_m=0.0, c_n_s_per_m=0.0)
    r = A.simulate(q, 0.01, locked=True, y0=A.initial_state(q, "static", locked=True, kick_m=1e-6),
                   save_every=1)
    d = r.delta_m - A.static_offsets(q)[1]
    s = np.signbit(d)
    idx = np.nonzero(s[1:] != s[:-1])[0]
    tz = r.t_s[idx] - d[idx] * (r.t_s[idx + 1] - r.t_s[idx]) / (d[idx + 1] - d[idx])
    period = 2 * np.mean(np.diff(tz))
    assert 2 * math.pi / period == pytest.approx(A.omega1_rad_s(q), rel=1e-5)


def test_absorber_exchanges_energy_at_beat_period():
    """Free eq2 model, tuned: a LOA kick beats between the two modes at ω_hi − ω_lo."""
    q = P0.with_(cm_n_s_per_m=0.0, c_n_s_per_m=0.0)
    r = A.simulate(q, 0.08, y0=A.initial_state(q, "static", kick_m=1e-6), save_every=10)
    t_env, env = r.envelope_m(2e-3)
    pair = A.linear_frequencies(q)
    t_beat = 2 * math.pi / (pair[1] - pair[0])
    i_min = np.argmin(env[t_env < 0.75 * t_beat])
    assert t_env[i_min] == pytest.approx(t_beat / 2, rel=0.1)
    assert env[i_min] < 0.5 * env[0]
