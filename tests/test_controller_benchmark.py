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
    study's bisection brackets the exact loop's edge within half a degree (rotor, mu = 0.1 mu_max)."""
    b = avc.controller_benchmark(avc.load_scenario(), ["fxlms-nb"], ["nominal"], quick=True)
    (e,) = b.edges
    assert 80.0 < e.edge_deg < 100.0
    assert e.diverged_deg - e.converged_deg <= 2.5
    assert e.converged_deg - 0.5 <= e.theory_deg <= e.diverged_deg + 0.5   # measured: 87.1 in 86.2-88.1
    assert e.runs >= 5


def test_leaky_loop_nears_its_fixed_point_at_the_leaky_loop_eigenvalue(scn):
    """The leaky variant (leak for 20 dB) on the rotor at 40, 60 and 80 deg phase error, 1 s runs: the rate
    at which its line's complex amplitude nears its fixed point (``approach_slope_db_per_s``) is the slowest
    adaptation pole of the exact loop with the leak (notch poles at (1 - mu beta) e^{+-j w},
    multichannel_loop_matrix's leak_factor) within 2 % (measured: 0.3 %); its envelope, which ends on the leak's
    level and not at the floor, is no measure of it (the fit there misses by 15 % at 60 deg)."""
    b = avc.controller_benchmark(scn, ["leaky-nb"], ["nominal", "phase-40", "phase-60", "phase-80"], quick=True,
                                 edges=False, duration_s=1.0)
    for cond in ("phase-40", "phase-60", "phase-80"):
        c = b.cell("leaky-nb", cond)
        tau_approach = -th.LOG10_E_DB / c.approach_slope_db_per_s
        assert tau_approach == pytest.approx(c.tau_eigen_s, rel=0.02), cond
        assert not c.settled and not c.grew
    # without the leak factor the same loop's eigenvalue is that of fxlms-nb: a leak of beta shortens tau
    c60 = b.cell("leaky-nb", "phase-60")
    rl_tau_no_leak = avc.controller_benchmark(scn, ["fxlms-nb"], ["nominal", "phase-60"], quick=True, edges=False,
                                              duration_s=0.1).cell("fxlms-nb", "phase-60").tau_eigen_s
    assert c60.tau_eigen_s < rl_tau_no_leak


def test_leaky_edge_lies_past_90_deg_where_the_leaky_loop_says(scn):
    """A leak moves the robustness edge past 90 deg (first order: cos phi = -mu beta / a, 96.4 deg for the
    20 dB leak); the bisection of runs brackets the exact leaky loop's edge within half a degree
    (measured: 94.1 in 93.8-95.6), and it lies between 90 deg and the first-order edge."""
    b = avc.controller_benchmark(scn, ["leaky-nb"], ["nominal"], quick=True)
    (e,) = b.edges
    nom = b.cell("leaky-nb", "nominal")
    a = 1.0 / (nom.tau_small_mu_s * scn.time.fs_hz) - nom.mu * nom.leak   # tau_small = 1 / (a + mu beta), phi = 0
    first_order = math.degrees(math.acos(-nom.mu * nom.leak / a))
    assert first_order == pytest.approx(96.38, abs=0.05)      # cos phi = -1/9 for the 20 dB leak
    assert e.converged_deg - 0.5 <= e.theory_deg <= e.diverged_deg + 0.5
    assert 90.0 < e.theory_deg < first_order


def test_edge_runs_are_journalled_and_resumed(scn, tmp_path, monkeypatch):
    """The edge bisection's runs go to the journal (one line each, naming the nominal cell they belong to);
    resumed, none is run again and the edges are the same."""
    journal = tmp_path / "cells.jsonl"
    kw = dict(variants=["fxlms-nb"], conditions=["nominal"], quick=True)
    first = avc.controller_benchmark(scn, journal=journal, **kw)
    lines = [json.loads(x) for x in journal.read_text().splitlines()]
    (e,) = first.edges
    assert len(lines) == 1 + e.runs and sum("edge_of" in x for x in lines) == e.runs
    nominal_id = lines[0]["id"]
    assert all(x["edge_of"] == nominal_id for x in lines[1:])
    # killed after three edge runs: drop the rest, resume
    journal.write_text("".join(json.dumps(x) + "\n" for x in lines[:4]))
    ran = []
    real = cb.run_cell
    monkeypatch.setattr(cb, "run_cell", lambda *a, **k: ran.append(a[2].name) or real(*a, **k))
    res = avc.controller_benchmark(scn, journal=journal, resume=True, **kw)
    assert len(ran) == e.runs - 3 and all(n.startswith("edge-") for n in ran)
    assert res.to_json() == first.to_json()
    ran.clear()
    assert avc.controller_benchmark(scn, journal=journal, resume=True, **kw).to_json() == first.to_json()
    assert ran == []


def test_edge_search_bisects_what_it_is_given():
    """edge_search on a fake run whose loop grows beyond 87.3 deg: the bracket closes on it."""
    calls = []

    def run(cond):
        calls.append(cond.phase_error_deg)
        return {"diverged": False, "approach_slope_db_per_s": cond.phase_error_deg - 87.3}
    res = cb.edge_search(None, cb.DEFAULT_VARIANTS["fxlms-nb"], {}, 1.0, tol_deg=0.5, run=run, theory=False)
    assert res.converged_deg <= 87.3 < res.diverged_deg and res.diverged_deg - res.converged_deg <= 0.5
    assert calls[:2] == [60.0, 120.0] and res.runs == len(calls)
    # no bracket: a loop that grows everywhere has no edge in [60, 120]
    none = cb.edge_search(None, cb.DEFAULT_VARIANTS["fxlms-nb"], {}, 1.0, theory=False,
                          run=lambda c: {"diverged": True, "approach_slope_db_per_s": None})
    assert none.edge_deg is None and none.runs == 1
    # a run whose line settled to round-off converges, whatever its slope
    settled = cb.edge_search(None, cb.DEFAULT_VARIANTS["fxlms-nb"], {}, 1.0, tol_deg=0.5, theory=False,
                             run=lambda c: {"diverged": c.phase_error_deg > 99.0, "settled": c.phase_error_deg < 80.0,
                                            "approach_slope_db_per_s": 1.0})
    assert settled.converged_deg <= 80.0 < settled.diverged_deg <= 80.5


# ------------------------------------------------------------------- determinism, journal, resume

SMALL = dict(variants=["fxlms-nb", "leaky-nb"], conditions=["nominal", "phase-60", "err-snr-20"], quick=True,
             edges=False)


@pytest.fixture(scope="module")
def scn():
    return avc.load_scenario()


@pytest.fixture(scope="module")
def small(scn):
    return avc.controller_benchmark(scn, **SMALL)


def test_the_same_matrix_twice_gives_the_same_json(scn, small):
    again = avc.controller_benchmark(scn, **SMALL)
    assert again.to_json() == small.to_json()
    doc = json.loads(small.to_json())
    assert len(doc["cells"]) == 6 and "timing" not in doc and "samples_per_s" not in small.to_json()
    assert small.timing["cells_run"] == 6 and small.timing["samples_per_s"] > 0


def test_killed_and_resumed_loses_no_cell_and_redoes_none(scn, small, tmp_path, monkeypatch):
    """A progress callback interrupts the matrix after 4 cells; resuming from the journal runs exactly
    the 2 others, and the result is the uninterrupted one."""
    journal = tmp_path / "cells.jsonl"
    seen = []

    def stop_after_four(n=1, label=None):
        seen.append(label)
        if len(seen) == 4:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        avc.controller_benchmark(scn, journal=journal, progress=stop_after_four, **SMALL)
    lines = journal.read_text().splitlines()
    assert len(lines) == 4
    ran = []
    real = cb._cell_job

    def counting(scn_, v, c, *a):
        ran.append((v.name, c.name))
        return real(scn_, v, c, *a)
    monkeypatch.setattr(cb, "_cell_job", counting)
    res = avc.controller_benchmark(scn, journal=journal, resume=True, **SMALL)
    done = {(json.loads(x)["case"]["variant"]["name"], json.loads(x)["case"]["condition"]["name"]) for x in lines}
    assert len(ran) == 2 and not set(ran) & done
    assert res.to_json() == small.to_json()
    assert res.timing["cells_resumed"] == 4 and res.timing["cells_run"] == 2
    assert len(journal.read_text().splitlines()) == 6
    # once more: nothing left to run
    ran.clear()
    assert avc.controller_benchmark(scn, journal=journal, resume=True, **SMALL).to_json() == small.to_json()
    assert ran == []


def test_a_torn_final_journal_line_is_run_again(scn, small, tmp_path):
    journal = tmp_path / "cells.jsonl"
    avc.controller_benchmark(scn, journal=journal, **SMALL)
    data = journal.read_bytes()
    journal.write_bytes(data[:-40])                     # a kill in the middle of the last write
    res = avc.controller_benchmark(scn, journal=journal, resume=True, **SMALL)
    assert res.timing["cells_run"] == 1 and res.to_json() == small.to_json()


def test_a_journal_is_not_overwritten_without_resume(scn, tmp_path):
    journal = tmp_path / "cells.jsonl"
    journal.write_text('{"id": "x", "case": {}}\n')
    with pytest.raises(avc.InputError) as e:
        avc.controller_benchmark(scn, journal=journal, **SMALL)
    assert e.value.parameter == "journal"
    with pytest.raises(avc.InputError) as e:          # a journal of another matrix
        avc.controller_benchmark(scn, journal=journal, resume=True, **SMALL)
    assert e.value.parameter == "resume"


def test_pool_and_executor_give_the_serial_json(scn, small):
    """Two spawned workers (avc.sweep.local_pool) and a thread executor: the same JSON as in-process."""
    from concurrent.futures import ThreadPoolExecutor

    assert avc.controller_benchmark(scn, workers=2, **SMALL).to_json() == small.to_json()
    with ThreadPoolExecutor(2) as ex:
        assert avc.controller_benchmark(scn, executor=ex, **SMALL).to_json() == small.to_json()


def test_dask_executor_gives_the_serial_json(scn, small):
    """A Dask LocalCluster of two single-threaded worker processes, through ``client.get_executor()``."""
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        assert avc.controller_benchmark(scn, executor=client.get_executor(), **SMALL).to_json() == small.to_json()


# ---------------------------------------------------------------------------- registries, cells

def test_a_user_variant_and_condition_join_the_matrix(scn):
    variants = cb.variant_registry()
    variants["slow-nb"] = cb.Variant("slow-nb", mu_fraction=0.05)
    conditions = {"nominal": cb.DEFAULT_CONDITIONS["nominal"], "phase-45": cb.Condition("phase-45", phase_error_deg=45.0)}
    b = avc.controller_benchmark(scn, [variants["fxlms-nb"], variants["slow-nb"]], conditions, quick=True,
                                 edges=False)
    assert [c["name"] for c in b.conditions] == ["nominal", "phase-45"]
    fast, slow = b.cell("fxlms-nb", "phase-45"), b.cell("slow-nb", "phase-45")
    assert slow.mu == pytest.approx(fast.mu / 2, rel=1e-9)
    # half the step size: twice the time constant, in the theory and in the fit
    assert slow.tau_small_mu_s == pytest.approx(2 * fast.tau_small_mu_s, rel=1e-9)
    assert slow.tau_fit_s == pytest.approx(2 * fast.tau_fit_s, rel=0.1)
    assert "slow-nb" not in cb.DEFAULT_VARIANTS         # the built-in registry is left as it was


def test_model_errors_do_not_apply_to_an_identified_model(scn):
    b = avc.controller_benchmark(scn, ["fxlms-nb-id"], ["nominal", "phase-60"], quick=True, edges=False)
    c = b.cell("fxlms-nb-id", "phase-60")
    assert not c.applies and c.attenuation_db is None and "not applicable" in c.verdict
    nom = b.cell("fxlms-nb-id", "nominal")      # 0.25 s of identification, then 0.25 s of control
    assert nom.applies and not nom.diverged and nom.attenuation_db > 10


def test_misadjustment_only_under_sensor_noise(small):
    """On the rotor (err-snr-20, mu = 0.1 mu_max, 0.5 s, a 0.1 s tail of one seed): the measured misadjustment
    is of the order of a / cos phi (measured 1.5x; 0.8x over 2 s: the one-mode test holds it to 25 %);
    with a leak the tone the leak leaves is part of the error, so no theory is given."""
    c = small.cell("fxlms-nb", "err-snr-20")
    assert 0.5 < c.misadjustment / c.misadjustment_theory < 2.0
    assert small.cell("fxlms-nb", "nominal").misadjustment is None
    leaky = small.cell("leaky-nb", "err-snr-20")
    assert leaky.misadjustment is not None and leaky.misadjustment_theory is None


def test_misadjustment_is_the_first_order_form(one_mode):
    """White sensor noise at 20 dB SNR on the one-mode plant, mu = 0.05 mu_max, 5 s (the steady tail the
    last 1 s), mean of 4 seeds: the physical error's power over the noise's is a / cos phi within 25 %
    (measured +11 % at 0 and 60 deg: the double-frequency terms the first-order form leaves out), and
    the ratio between 60 and 0 deg is 1/cos 60 = 2 within 10 %."""
    plant, _, s, mu_max = one_mode
    d = np.cos(2 * np.pi * F_LINE * np.arange(100_000) / FS)
    got = {}
    for phi in (0.0, 60.0):
        shat = s * np.exp(-1j * math.radians(phi))
        ms = []
        for seed in range(4):
            r = avc.fxlms(plant, disturbance=d, form="narrowband", frequencies_hz=[F_LINE],
                          model=np.array([[[shat]]]), mu=0.05 * mu_max, snr_err_db=20.0, seed=seed).result
            e = np.asarray(r.tail_e)[:, 0]
            ms.append(np.mean(e ** 2) / np.mean((np.asarray(r.tail_e_measured)[:, 0] - e) ** 2))
        got[phi] = float(np.mean(ms))
        pred = th.misadjustment(th.effective_a(0.05 * mu_max, abs(s), abs(shat)), phi)
        assert got[phi] == pytest.approx(pred, rel=0.25)
    assert got[60.0] / got[0.0] == pytest.approx(2.0, rel=0.1)


def test_normalised_loop_slows_with_a_too_large_model(scn):
    b = avc.controller_benchmark(scn, ["fxlms-nb", "nfxlms-nb"], ["nominal", "gain-2"], quick=True, edges=False)
    plain, norm = b.cell("fxlms-nb", "gain-2"), b.cell("nfxlms-nb", "gain-2")
    nom = b.cell("fxlms-nb", "nominal")
    assert plain.tau_small_mu_s == pytest.approx(nom.tau_small_mu_s / 2, rel=1e-6)   # a doubles
    assert norm.tau_small_mu_s == pytest.approx(nom.tau_small_mu_s * 2, rel=1e-6)    # a halves
    for c in (plain, norm):
        assert c.tau_fit_s == pytest.approx(c.tau_eigen_s, rel=0.1)


def test_grid_and_record_fields(small):
    g = small.grid("attenuation_db")
    assert g.shape == (2, 3) and g[0, 0] == small.cell("fxlms-nb", "nominal").attenuation_db
    assert np.isnan(small.grid("misadjustment")[0, 0])
    assert repr(small).startswith("ControllerBenchmark(") and "\n" not in repr(small)


@pytest.mark.parametrize("kw, param", [
    (dict(variants=["nope"]), "variants"),
    (dict(variants="fxlms-nb"), "variants"),
    (dict(conditions=["nominal", "nominal"]), "conditions"),
    (dict(conditions=[cb.Condition("nominal", phase_error_deg=10.0)]), "conditions"),
    (dict(variants=[cb.Variant("x", form="iir")]), "variants"),
    (dict(variants=[cb.Variant("x", update="rls")]), "variants"),
    (dict(variants=[cb.Variant("x", update="modified", form="fir", taps=8)]), "variants"),
    (dict(variants=[cb.Variant("x", update="modified", model="online")]), "variants"),
    (dict(duration_s=0.0), "duration_s"),
    (dict(mesh_hz=20_000.0), "mesh_hz"),
    (dict(workers=0), "workers"),
    (dict(resume=True), "resume"),
    (dict(progress=3), "progress"),
])
def test_bad_input_names_the_parameter(scn, kw, param):
    with pytest.raises(avc.AvcError) as e:
        avc.controller_benchmark(scn, **{"quick": True, "edges": False, **kw})
    assert e.value.parameter == param


def test_fir_weight_error_decays_along_each_eigenvector_at_one_over_mu_lambda():
    """The FIR form on a white reference: the mean weight error projected on each eigenvector q_i of the
    filtered reference's autocorrelation R (R_ij = sum_k h_k h_{k+|i-j|}, h the path's impulse response,
    unit-variance reference) decays with the time constant 1/(mu lambda_i) samples within 20 % (measured:
    within 15 %, the two fast, nearly equal eigenvalues the farthest). A python-control plant, one mode
    at 3 kHz, zeta 0.4 (h dies out in 40 samples); the disturbance input has the actuator's input
    vector and takes -w_t * r one sample late, so the optimum is exactly w_t (6 taps); mu = 0.01 x 2/trR,
    so the slowest mode (tau 24 000 samples) decays within the 145 000; the mean over 8 seeds."""
    from avc.engine.paths import impulse_responses

    L = 6
    wn, z = 2 * np.pi * 3000.0, 0.4
    sys = control.ss([[0, 1], [-wn ** 2, -2 * z * wn]], [[0, 0], [wn ** 2, wn ** 2]], [[1, 0]], [[0, 0]])
    plant = avc.Plant.from_statespace(sys, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])
    h = impulse_responses(plant, 64, 1)[0, 0]
    R = np.array([[np.sum(h[:64 - abs(i - j)] * h[abs(i - j):]) for j in range(L)] for i in range(L)])
    lam, Q = np.linalg.eigh(R)
    mu = 0.01 * 2 / np.trace(R)
    n_samples = int(6 / (mu * lam[0]))
    w_t = np.array([0.5, -0.3, 0.2, 0.1, -0.05, 0.02])
    every = 4
    projections = []
    for seed in range(8):
        x = np.random.default_rng(100 + seed).standard_normal(n_samples)
        d_in = -np.convolve(x, np.concatenate([[0.0], w_t]))[:n_samples]
        run = avc.fxlms(plant, reference=x, disturbance=d_in, form="fir", taps=L, frequencies_hz=[1000.0], model=h,
                        mu=mu, weight_every=every, check_stability=False)
        assert np.allclose(run.weights[0], w_t, atol=1e-3)
        projections.append((run.weight_history[:, 0, :] - w_t) @ Q)
    v = np.mean(projections, axis=0) / ((0.0 - w_t) @ Q)          # 1 at the start, each mode
    n = np.arange(v.shape[0]) * every
    for i in range(L):
        stop = int(np.argmax(v[:, i] < 0.05))
        keep = np.nonzero((v[:stop, i] < 0.8) & (v[:stop, i] > 0.05))[0]
        tau = -1.0 / np.polyfit(n[keep], np.log(v[keep, i]), 1)[0]
        assert tau == pytest.approx(1.0 / (mu * lam[i]), rel=0.2), i
