"""Controller benchmarks (avc.controller_benchmark): each measure beside its theory, the robustness edge,
determinism and resume, the registries and the bad input."""
from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

import avc
from avc.engine.arrays import loop_arrays
from avc.engine.paths import secondary_path
from avc.studies import controller_theory as th
from avc.studies import controllers as cb

FS = 20_000.0
F_LINE = 200.0          # 100 samples a period: whole-period windows of the envelope


@pytest.fixture(scope="module")
def one_mode():
    """A python-control plant, one mode at 2 kHz (zeta 0.05) far above the 200 Hz line: the rotor's runs
    are fast too, but here the path is simple enough that the first-order formula must hold."""
    wn, z = 2 * np.pi * 2000.0, 0.05
    # (the actuator's gain makes |S|^2 ~ 1e-9 >> the normaliser's eps = 1e-12)
    sys = control.ss([[0, 1], [-wn ** 2, -2 * z * wn]], [[0, 0], [1, 5e3]], [[1, 0]], [[0, 0]])
    plant = avc.Plant.from_statespace(sys, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    n = np.arange(40_000)
    d = np.cos(2 * np.pi * F_LINE * n / FS)
    s = secondary_path(plant, [F_LINE], 1)[0, 0, 0]
    mu_max = avc.fxlms(plant, disturbance=d[:2000], form="narrowband", frequencies_hz=[F_LINE]).mu_max
    return plant, d, s, mu_max


def _envelope_tau(run):
    """The fitted time constant [s] of the error's amplitude, block RMS over whole periods."""
    e = run.error[:, 0]
    nb = len(e) // 100
    env = np.sqrt(2 * np.mean(e[:nb * 100].reshape(nb, 100) ** 2, axis=1))
    t = (np.arange(nb) + 0.5) * 100 / FS
    return th.fit_time_constant(t, 20 * np.log10(env + 1e-300)).tau_s


def _run(one_mode, phi_deg, frac, leak=0.0, normalized=False):
    plant, d, s, mu_max = one_mode
    shat = s * np.exp(-1j * math.radians(phi_deg))
    mu = frac * mu_max
    if normalized:
        mu = mu * abs(shat) ** 2      # the same mu_eff: mu_bar / |Shat|^2
    return avc.fxlms(plant, disturbance=d, form="narrowband", frequencies_hz=[F_LINE], model=np.array([[[shat]]]),
                     mu=mu, leak=leak, normalized=normalized, check_stability=False), shat, mu


@pytest.mark.parametrize("phi_deg", [0.0, 30.0, 60.0])
@pytest.mark.parametrize("normalized", [False, True])
def test_small_mu_time_constant_is_the_first_order_prediction(one_mode, phi_deg, normalized):
    """mu = 0.1 mu_max on the one-mode plant: the fitted envelope time constant equals
    2 / (mu_eff |S||Shat| cos phi) samples within 20 % (measured: within 3 %)."""
    run, shat, mu = _run(one_mode, phi_deg, 0.1, normalized=normalized)
    s = one_mode[2]
    mu_eff = th.effective_mu(mu, normalized, abs(shat) ** 2)
    pred = th.decay_prediction(th.effective_a(mu_eff, abs(s), abs(shat)), phi_deg, FS)
    tau = _envelope_tau(run)
    assert tau == pytest.approx(pred.tau_small_mu_s, rel=0.2)
    assert tau == pytest.approx(pred.tau_small_mu_s, rel=0.05)     # the margin actually seen


@pytest.mark.parametrize("phi_deg", [80.0, 85.0, 88.0])
def test_near_90_deg_time_constant_is_the_exact_eigenvalue(one_mode, phi_deg):
    """Near 90 deg (one-mode plant, mu = 0.1 mu_max): the fitted time constant equals -1/ln(rho) of the
    adaptation pole of the exact loop (plant, delay line, notch) within 20 % (measured: within 1 %);
    at 88 deg the first-order formula is already 0.8 % off, so the eigenvalue is the sharper reference."""
    plant, _, s, _ = one_mode
    run, shat, mu = _run(one_mode, phi_deg, 0.1)
    om = np.array([2 * np.pi * F_LINE / FS])
    _, rho = th.loop_poles(loop_arrays(plant, None), om, np.array([[[shat]]]), mu, 1)
    tau_eig = th.decay_prediction(th.effective_a(mu, abs(s), abs(shat)), phi_deg, FS, rho).tau_eigen_s
    assert _envelope_tau(run) == pytest.approx(tau_eig, rel=0.02)


def test_adaptation_pole_is_not_a_slow_plant_mode():
    """On the rotor a lightly damped mode is slower than the adaptation: the spectral radius is that
    mode's, the adaptation pole is the one the envelope follows (fit within 5 %)."""
    b = avc.controller_benchmark(avc.load_scenario(), ["fxlms-nb"], ["nominal"], quick=True, edges=False)
    c = b.cell("fxlms-nb", "nominal")
    assert c.tau_fit_s == pytest.approx(c.tau_eigen_s, rel=0.05)


def test_leak_attenuation_is_the_closed_form(one_mode):
    """Leakage on the one-mode plant, exact model: the steady line attenuation equals
    20 log10(1 + |S|^2 / (2 beta)) within 0.5 dB, for beta chosen to leave 10 and 30 dB."""
    s = one_mode[2]
    for target in (10.0, 30.0):
        beta = th.leak_for_attenuation(target, abs(s))
        run, _, _ = _run(one_mode, 0.0, 0.1, leak=beta)
        assert th.leak_attenuation_db(beta, s) == pytest.approx(target, abs=1e-9)
        assert run.attenuation_db[0] == pytest.approx(target, abs=0.5)


def test_leak_on_the_rotor_beside_the_closed_form():
    """The leaky variant on the rotor (leak for 20 dB), nominal and with a 2x magnitude error: the cell's
    attenuation is its closed form 20 log10|1 + conj(Shat) S/(2 beta)| within 0.5 dB."""
    b = avc.controller_benchmark(avc.load_scenario(), ["leaky-nb"], ["nominal", "gain-2"], quick=True, edges=False)
    for cond in ("nominal", "gain-2"):
        c = b.cell("leaky-nb", cond)
        assert c.attenuation_db == pytest.approx(c.attenuation_theory_db, abs=0.5)
    assert b.cell("leaky-nb", "nominal").attenuation_theory_db == pytest.approx(20.0, abs=1e-9)


def test_edge_by_bisection_is_the_90_deg_rule(one_mode):
    """The narrowband loop at small mu stops converging between 80 and 100 deg of phase error, and the
    study's bisection lands within its bracket of the exact loop's edge (rotor, mu = 0.1 mu_max)."""
    b = avc.controller_benchmark(avc.load_scenario(), ["fxlms-nb"], ["nominal"], quick=True)
    (e,) = b.edges
    assert 80.0 < e.edge_deg < 100.0
    assert e.diverged_deg - e.converged_deg <= 2.5
    assert abs(e.edge_deg - e.theory_deg) < 3.0
    assert e.runs >= 5


def test_edge_search_bisects_what_it_is_given():
    """edge_search on a fake run whose loop grows beyond 87.3 deg: the bracket closes on it."""
    calls = []

    def run(cond):
        calls.append(cond.phase_error_deg)
        return {"grew": cond.phase_error_deg > 87.3}
    res = cb.edge_search(None, cb.DEFAULT_VARIANTS["fxlms-nb"], {}, 1.0, tol_deg=0.5, run=run, theory=False)
    assert res.converged_deg <= 87.3 < res.diverged_deg and res.diverged_deg - res.converged_deg <= 0.5
    assert calls[:2] == [60.0, 120.0] and res.runs == len(calls)
    # no bracket: a loop that grows everywhere has no edge in [60, 120]
    none = cb.edge_search(None, cb.DEFAULT_VARIANTS["fxlms-nb"], {}, 1.0, run=lambda c: {"grew": True}, theory=False)
    assert none.edge_deg is None and none.runs == 1
