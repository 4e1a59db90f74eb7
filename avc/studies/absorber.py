"""Study layer of the internal-resonance absorber (Jin et al. 2022): design constants, slow flow
(Table 3, Figs. 3, 6, 7, 8) and the time-domain cases of Figs. 4-5 and Sec. 5.2-5.3, each result
beside the paper's claim, with the assumptions of docs/absorber.rst that were used.

SI inside; µm only in the ``*_um`` output keys. The paper's time-domain numbers are not expected to
reproduce (docs/absorber.rst): the physics is reported as found, never tuned.
"""
from __future__ import annotations

import math
import time

import numpy as np

from avc.scenario import AbsorberScenario
from avc.errors import InputError
from avc.studies.result import StudyResult
from plant import absorber as A

CASES = ("fig5", "transient", "periodic", "te")


class ParamsReport(StudyResult):
    """What :func:`params_report` returns: design and modal constants beside the paper's."""


class SlowFlowStudy(StudyResult):
    """What :func:`slowflow_study` returns: Δa1(σ), bandwidths, decay rates beside Table 3."""


class AbsorberSimulation(StudyResult):
    """What :func:`simulate_case` returns: the case's rows and amplitudes; ``result["_series"]`` holds
    the time histories (for the npz and the plots; left out of ``to_dict()``)."""
MODELS = A.MODELS

# Table 3 of the paper: Δa1 (x 1e-5) against σ
PAPER_TABLE3 = {-0.4: 3.254, -0.35: 3.754, -0.3: 4.345, -0.25: 5.036, -0.2: 5.842, -0.15: 6.749,
                -0.1: 7.773, -0.05: 8.865, 0.0: 10.0, 0.05: 8.860, 0.1: 7.772, 0.15: 6.756,
                0.2: 5.841, 0.25: 5.037, 0.3: 4.343, 0.35: 3.754}
PAPER_BANDWIDTH = (-1.4, 1.4)

ASSUMPTIONS = {
    1: "Table 1 'Meshing damping (kg mm^2)' 43.52/212.96 read as inertias Ip, Ig",
    2: "k0 = 6.89e4 N/mm (Table 1) for omega1, k and the slow flow; time domain run with 6.67e4 and 6.89e4",
    3: "base radii Rb = m z cos(25 deg)/2: Rp = 22.658 mm, Rg = 33.987 mm",
    4: "km = k0 + k1 cos(omega_m t), k1 = 3.121e7 N/m, omega_m = 20 x 800 = 16000 rad/s",
    5: "800 rad/s is the pinion speed; gear speed 533.3 rad/s",
    6: "xi2 omega2 (not xi1 omega2) in D1 a2",
    7: "xi1 = 5e-4 in the slow flow; cm = 0.2 N s/m in the time domain",
    8: "Fig. 6 xi values read both as printed (i) and as physical, xi/eps (ii)",
    9: "Eq. (2) with a free pinion is the default model; Eqs. (12)-(13) the 'paper' variant",
    10: "free pinion driven by Tp = Tg Rp/Rg, starting at 800 rad/s",
    11: "'without absorber' = absorber locked at x = 0 (Ig + m r^2 kept)",
    12: "initial states: Fig. 5 (i) static equilibrium, (ii) unloaded start; Sec. 5.2 readings A, B, C",
    13: "k = 2.32e4 N/mm as quoted (omega2 = 34059 rad/s)",
    14: "amplitude = half peak-to-peak of delta over 20 ms (Figs. 5, 11, 12) or 5 ms (Sec. 5.2) ending at the check time",
    15: "half-power bandwidth by both max/2 and max/sqrt(2)",
    16: "mu^2 x centrifugal softening kept in the time domain, dropped in the slow flow",
}
CASE_ASSUMPTIONS = {"fig5": (1, 2, 3, 4, 5, 9, 10, 11, 12, 13, 14), "transient": (1, 2, 3, 5, 9, 10, 11, 12, 13, 14),
                    "periodic": (1, 2, 3, 4, 5, 9, 10, 11, 12, 13, 14), "te": (1, 2, 3, 4, 5, 9, 10, 11, 12, 13, 14)}
TE_SIGN = "mesh force km (delta - e) + cm (delta' - e'), e = e0 + e1 sin(omega_m t): positive e relieves the mesh"

# the paper's claims: (check time s, without µm, with µm); None where the paper gives no number
PAPER_CLAIMS = {
    "fig5": {"initial": None, "checks": [(8.0, 39.01, 26.48)], "source": "Sec. 4.1, Fig. 5"},
    "transient": {"initial": 20.5, "checks": [(0.3, None, {1.0: 13.5, 9.5: 4.0})], "source": "Sec. 5.2, Fig. 10"},
    "periodic": {"initial": 37.0, "checks": [(2.0, 32.0, 27.5), (6.0, 30.5, 22.0)], "source": "Sec. 5.3, Fig. 11"},
    "te": {"initial": 68.5, "checks": [(2.0, 59.5, 48.0), (4.0, 52.0, 39.0)], "source": "Sec. 5.3, Fig. 12"},
}


def _check_model(model):
    if model not in MODELS:
        raise InputError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")


# ------------------------------------------------------------------------------------------------
# params
# ------------------------------------------------------------------------------------------------
def params_report(scn: AbsorberScenario, model: str = "eq2") -> ParamsReport:
    """Design and modal constants (SI, nondimensional where stated) with the paper's values beside."""
    _check_model(model)
    p = scn.params
    mc = A.modal_constants(p, model)
    xs, ds = A.static_offsets(p)
    out = {
        "model": model,
        "omega1_rad_s": mc["omega1_rad_s"], "paper_omega1_rad_s": 3.4026e4,
        "omega1_k0_6p67e7_rad_s": mc["omega1_k0_6p67e7_rad_s"],
        "omega2_rad_s": mc["omega2_rad_s"],
        "k_n_per_m": mc["k_tuned_n_per_m"], "paper_k_n_per_m": 2.32e7, "k_used_n_per_m": p.k_n_per_m,
        "c_n_s_per_m": mc["c_xi2_0p007_n_s_per_m"], "paper_c_n_s_per_m": 9.5, "c_used_n_s_per_m": p.c_n_s_per_m,
        "xi1_from_cm": mc["xi1"], "xi1_slow": p.xi1_slow, "xi2": mc["xi2"],
        "mbar": mc["mbar"], "mu": mc["mu"], "mu_hat": mc["mu_hat"], "epsilon": p.epsilon,
        "P": mc["P"], "Q": mc["Q"], "kappa": mc["kappa"], "kappa_phys_rad_s": mc["kappa_phys_rad_s"],
        "v": mc["v"], "kappa_paper_model": A.modal_constants(p, "paper")["kappa"],
        "kappa_eq2_model": A.modal_constants(p, "eq2")["kappa"],
        "omega_clamped_pinion_rad_s": mc["omega_clamped_pinion_rad_s"],
        "detuning_rad_s": mc["detuning_rad_s"],
        "rp_m": p.rp_m, "rg_m": p.rg_m, "ig_star_kg_m2": p.ig_star_kg_m2, "me_kg": p.me_kg,
        "omega_g_rad_s": p.omega_g_rad_s, "tp_n_m": p.tp_balanced_n_m,
        "x_s_m": xs, "delta_s_m": ds,
        "linear_locked_rad_s": A.linear_frequencies(p, locked=True).tolist(),
        "linear_free_rad_s": A.linear_frequencies(p).tolist(),
        "step_s": A.step_size(p.with_(k1_n_per_m=scn.get("operation", "k1_n_per_m")),
                              scn.get("time", "n_per_period"))[0],
        "assumptions": [ASSUMPTIONS[i] for i in (1, 2, 3, 5, 6, 7, 9, 13)],
    }
    return ParamsReport(out)


# ------------------------------------------------------------------------------------------------
# slow flow
# ------------------------------------------------------------------------------------------------
SIGMA_LIMIT = 10.0


def sigma_grid(sigma_min: float, sigma_max: float, sigma_step: float) -> np.ndarray:
    """Inclusive σ grid; validates the range (InputError on NaN, step <= 0, empty range)."""
    for name, v in (("sigma_min", sigma_min), ("sigma_max", sigma_max), ("sigma_step", sigma_step)):
        if not math.isfinite(v):
            raise InputError(f"{name}: must be finite, got {v!r}", parameter=name)
        if abs(v) > SIGMA_LIMIT:      # (a detuning of order 1 is already far outside the resonance)
            raise InputError(f"{name}: must lie in [-{SIGMA_LIMIT:g}, {SIGMA_LIMIT:g}], got {v!r}", parameter=name)
    if sigma_step <= 0:
        raise InputError(f"sigma_step: must be > 0, got {sigma_step:g}", parameter="sigma_step")
    if sigma_max < sigma_min:
        raise InputError(f"sigma_max: empty sigma range: sigma_max {sigma_max:g} < sigma_min {sigma_min:g}",
                         parameter="sigma_max")
    n_f = (sigma_max - sigma_min) / sigma_step + 1
    if n_f > 100001:
        raise InputError(f"sigma_step: too many sigma points ({n_f:.3g}); use a larger sigma_step", parameter="sigma_step")
    n = int(math.floor((sigma_max - sigma_min) / sigma_step + 1e-9)) + 1
    return np.round(sigma_min + sigma_step * np.arange(n), 12)


def slowflow_study(scn: AbsorberScenario, model: str = "paper", sigma_min: float = -0.4,
                   sigma_max: float = 0.35, sigma_step: float = 0.05) -> SlowFlowStudy:
    """Δa1(σ) (closed form and the numerical slow flow over 0..t1_end), bandwidth (both criteria,
    closed form and from the samples), Fig. 6 decay rates (both readings), ξ2 of fastest decay,
    next to the paper's Table 3 and bandwidth. Amplitudes nondimensional; Δa1 also x 1e-5."""
    _check_model(model)
    p = scn.params
    sig = sigma_grid(sigma_min, sigma_max, sigma_step)
    t1 = scn.get("slowflow", "t1_end")
    closed = A.delta_a1_closed(p, sig, model)
    numeric = A.delta_a1_numeric(p, sig, model, T1_end=t1, n_out=int(min(200001, max(2001, 20 * t1))))
    paper = [PAPER_TABLE3.get(round(float(s), 6)) for s in sig]
    xi2 = scn.get("slowflow", "fig6_xi2")
    mc = A.modal_constants(p, model)
    return SlowFlowStudy({
        "model": model,
        "sigma": sig.tolist(),
        "delta_a1": (numeric * 1e5).tolist(),
        "delta_a1_units": "x 1e-5 (a1 nondimensional, a1(0) = a10)",
        "delta_a1_closed": (closed * 1e5).tolist(),
        "paper_table3": paper,
        "paper_table3_full": {str(k): v for k, v in PAPER_TABLE3.items()},
        "kappa": mc["kappa"], "v": mc["v"], "P": mc["P"], "Q": mc["Q"], "a10": p.a10,
        "epsilon": p.epsilon, "t1_end": t1,
        "bandwidth": {**A.bandwidth(p, model), "from_samples": A.bandwidth_from_samples(sig, numeric)},
        "paper_bandwidth": list(PAPER_BANDWIDTH),
        "decay": {"xi2": list(xi2),
                  "rate_printed": A.decay_rate(p, xi2, model, reading="printed").tolist(),
                  "rate_scaled": A.decay_rate(p, xi2, model, reading="scaled").tolist(),
                  "rate_units": "per unit slow time T1 = eps omega1 t",
                  "optimum_printed": A.optimal_xi2(p, model, "printed"),
                  "optimum_scaled": A.optimal_xi2(p, model, "scaled"),
                  "paper_best_xi2": 0.007},
        "assumptions": [ASSUMPTIONS[i] for i in (2, 5, 6, 7, 8, 9, 15, 16)],
    })


# ------------------------------------------------------------------------------------------------
# time-domain cases
# ------------------------------------------------------------------------------------------------
def _runs(scn: AbsorberScenario, case: str, model: str):
    """The list of runs of a case: dicts with label, group, locked, params, y0 and simulate kwargs."""
    base = scn.params
    tv = scn.values["time"]
    op = scn.values["operation"]
    runs = []

    def add(group, label, p, locked, y0, **kw):
        runs.append({"group": group, "label": label, "params": p, "locked": locked, "y0": y0, "kw": kw})

    if case in ("fig5", "periodic", "te"):
        c = tv["fig5_c_n_s_per_m"] if case == "fig5" else base.c_n_s_per_m
        e1 = op["e1_m"] if case == "te" else 0.0
        variants = [(k0, op["mesh_freq_rad_s"]) for k0 in tv["k0_values_n_per_m"]]
        if case == "fig5":
            variants.append((tv["k0_values_n_per_m"][0], 2 * math.pi * op["mesh_freq_rad_s"]))
        ics = ("static", "unloaded") if case == "fig5" else ("unloaded", "static")
        for ic in ics:
            for k0, wm in variants:
                if wm != op["mesh_freq_rad_s"] and ic != "static":
                    continue
                p = base.with_(k0_n_per_m=k0, k1_n_per_m=op["k1_n_per_m"], omega_mesh_rad_s=wm,
                               c_n_s_per_m=c, e1_m=e1)
                lit = " literal 2pi*omega_m" if wm != op["mesh_freq_rad_s"] else ""
                group = f"IC {'(i) static' if ic == 'static' else '(ii) unloaded'}, k0 = {k0:.3g} N/m{lit}"
                for locked in (True, False):
                    add(group, "without" if locked else f"with c = {c:g}", p, locked,
                        A.initial_state(p, ic, model=model, locked=locked),
                        reading=ic, k0=k0, wm=wm, c=None if locked else c)
        return runs
    # transient (Sec. 5.2)
    kick = tv["transient_kick_m"]
    tr = tv["ramp_s"]
    for k0 in tv["k0_values_n_per_m"]:
        p0 = base.with_(k0_n_per_m=k0, k1_n_per_m=0.0)
        group = f"reading A (static + {kick * 1e6:.3g} um LOA kick), k0 = {k0:.3g} N/m"
        for locked, c in [(True, None)] + [(False, c) for c in tv["transient_c_n_s_per_m"]]:
            p = p0 if c is None else p0.with_(c_n_s_per_m=c)
            add(group, "without" if locked else f"with c = {c:g}", p, locked,
                A.initial_state(p, "static", model=model, locked=locked, kick_m=kick), reading="A", k0=k0, c=c)
    if model == "eq2":
        k0 = tv["k0_values_n_per_m"][0]
        p0 = base.with_(k0_n_per_m=k0, k1_n_per_m=0.0)
        j_rigid = p0.ig_star_kg_m2 + p0.ip_kg_m2 * p0.rg_m ** 2 / p0.rp_m ** 2
        pulse = (p0.rp_m / p0.rg_m) * j_rigid * p0.omega_g_rad_s / tr
        for reading, kw in (("B", {"drive": "prescribed", "w_ref_rad_s": 0.0, "t_ramp_s": tr}),
                            ("C", {"w_ref_rad_s": 0.0, "pulse_n_m": pulse, "pulse_end_s": tr})):
            desc = ("prescribed pinion ramp 0->800 rad/s in 1 ms from rest" if reading == "B"
                    else f"free pinion, torque pulse +{pulse:.1f} N m for 1 ms from rest")
            group = f"reading {reading} ({desc}), k0 = {k0:.3g} N/m"
            for locked, c in [(True, None)] + [(False, c) for c in tv["transient_c_n_s_per_m"]]:
                p = p0 if c is None else p0.with_(c_n_s_per_m=c)
                add(group, "without" if locked else f"with c = {c:g}", p, locked, np.zeros(6),
                    reading=reading, k0=k0, c=c, sim=kw)
    return runs


def case_settings(scn: AbsorberScenario, case: str) -> tuple[float, float]:
    """(t_end_s, window_s) of a case from the scenario."""
    tv = scn.values["time"]
    return {"fig5": (tv["fig5_t_end_s"], tv["fig5_window_s"]),
            "transient": (tv["transient_t_end_s"], tv["transient_window_s"]),
            "periodic": (tv["periodic_t_end_s"], tv["periodic_window_s"]),
            "te": (tv["te_t_end_s"], tv["periodic_window_s"])}[case]


def simulate_case(scn: AbsorberScenario, case: str, model: str = "eq2", t_end_s: float | None = None,
                  progress=None, allow_large: bool = False) -> AbsorberSimulation:
    """Run every reading of a case with and without the absorber; amplitudes (half peak-to-peak of
    delta, µm) at the paper's check times beside the paper's numbers. Returns the JSON-able record plus
    ``_series`` (arrays for the plots/npz, removed before printing). ``progress``: a callback,
    ``progress(0, total=n_steps)`` once, then ``progress(n)`` after each chunk of n RK4 steps.
    ``allow_large``: run even when the RK4 steps are estimated above :mod:`avc.worklimits`' limits
    (refused otherwise, with the estimate, before the first step)."""
    if case not in CASES:
        raise InputError(f"unknown case {case!r}; expected one of {', '.join(CASES)}")
    _check_model(model)
    t_case, window = case_settings(scn, case)
    if t_end_s is not None:
        if not (math.isfinite(t_end_s) and t_end_s > 0):
            raise InputError(f"t_end_s: must be > 0, got {t_end_s!r}", parameter="t_end_s")
        from avc.schema import ABSORBER_SCHEMA

        ABSORBER_SCHEMA["time"][f"{case}_t_end_s"].check("t_end_s", t_end_s)     # the case's own range
        t_case = t_end_s
    if window > t_case:
        raise InputError(f"amplitude window {window:g} s is longer than the run ({t_case:g} s)")
    claims = PAPER_CLAIMS[case]
    checks = [c for c in claims["checks"] if c[0] <= t_case + 1e-12] or [(t_case, None, None)]
    runs = _runs(scn, case, model)
    npp = scn.get("time", "n_per_period")
    hs = [A.step_size(r["params"], npp, model)[0] for r in runs]
    total = sum(math.ceil(t_case / h / 100) * 100 for h in hs)
    from avc import worklimits

    worklimits.check(worklimits.absorber_steps(total, inputs=(("t_end_s", t_case),)), allow_large)
    progress = progress if callable(progress) else None
    if progress is not None:
        progress(0, total=total)
    t0 = time.perf_counter()
    results = []
    for r, h in zip(runs, hs):
        kw = r["kw"].get("sim", {})
        res = A.simulate(r["params"], t_case, model=model, locked=r["locked"], y0=r["y0"], h_s=h,
                         save_every=100, progress=progress, **kw)
        results.append(res)
    wall = time.perf_counter() - t0
    # rows: one per (group, with-run), "without" = the locked run of the group
    rows = []
    series = {}
    for i, (r, res) in enumerate(zip(runs, results)):
        t_env, env = res.envelope_m(window)
        key = f"run{i}"
        series[f"{key}_t_s"] = t_env
        series[f"{key}_amp_m"] = env
        series[f"{key}_tblock_s"] = res.t_s[1:]
        series[f"{key}_delta_min_m"] = res.delta_min_m
        series[f"{key}_delta_max_m"] = res.delta_max_m
        xi = 2 if model == "eq2" else 1
        series[f"{key}_x_m"] = res.y[:, xi]
        r["series_key"] = key
        r["result"] = res
    groups = []
    for r in runs:
        if r["group"] not in groups:
            groups.append(r["group"])
    for g in groups:
        members = [r for r in runs if r["group"] == g]
        wo = [r for r in members if r["locked"]][0]
        for w in (r for r in members if not r["locked"]):
            row = {"group": g, "label": w["label"], "reading": w["kw"]["reading"],
                   "k0_n_per_m": w["kw"]["k0"], "c_n_s_per_m": w["kw"]["c"],
                   "mesh_freq_rad_s": w["kw"].get("wm"), "h_s": w["result"].h_s,
                   "initial_without_um": 1e6 * wo["result"].amplitude_m(window, window),
                   "initial_with_um": 1e6 * w["result"].amplitude_m(window, window),
                   "paper_initial_um": claims["initial"], "checkpoints": [],
                   "series": {"without": wo["series_key"], "with": w["series_key"]}}
            for tc, pw, pa in checks:
                if isinstance(pa, dict):
                    pa = pa.get(w["kw"]["c"])
                row["checkpoints"].append({
                    "t_s": tc, "window_s": window,
                    "amplitude_without_um": 1e6 * wo["result"].amplitude_m(tc, window),
                    "amplitude_with_um": 1e6 * w["result"].amplitude_m(tc, window),
                    "paper_without_um": pw, "paper_with_um": pa})
            rows.append(row)
    primary = _primary(case, rows, scn)
    last = primary["checkpoints"][-1]
    amp_wo, amp_w = last["amplitude_without_um"], last["amplitude_with_um"]
    return AbsorberSimulation({
        "case": case, "model": model, "source": claims["source"],
        "primary": f"{primary['group']}, {primary['label']}",
        "t_eval_s": last["t_s"], "window_s": window, "t_end_s": t_case,
        "amplitude_without_um": amp_wo, "amplitude_with_um": amp_w,
        "reduction_pct": 100.0 * (1.0 - amp_w / amp_wo) if amp_wo > 0 else None,
        "paper_without_um": last["paper_without_um"], "paper_with_um": last["paper_with_um"],
        "paper_initial_um": claims["initial"],
        "rows": rows,
        "n_runs": len(runs), "n_steps_total": int(sum(r.n_steps for r in results)), "wall_s": wall,
        "transmission_error_sign": TE_SIGN,
        "assumptions": [ASSUMPTIONS[i] for i in CASE_ASSUMPTIONS[case]]
                       + (["case 'te': e0 = 0 (not given), e1 from operation.e1_m, phase 0"] if case == "te" else [])
                       + (["readings B and C need the rigid mode: eq2 model only"] if case == "transient" and model == "paper" else []),
        "note": "the paper's time-domain numbers are not expected to reproduce (docs/absorber.rst); "
                "physics reported as found, not tuned",
        "_series": series,
    })


def _primary(case, rows, scn):
    k0 = scn.get("time", "k0_values_n_per_m")[0]
    if case == "transient":
        want = [r for r in rows if r["reading"] == "A" and r["k0_n_per_m"] == k0 and r["c_n_s_per_m"] == 9.5]
    else:
        ic = "static" if case == "fig5" else "unloaded"
        want = [r for r in rows if r["reading"] == ic and r["k0_n_per_m"] == k0
                and r["mesh_freq_rad_s"] == scn.get("operation", "mesh_freq_rad_s")]
    return want[0] if want else rows[0]
