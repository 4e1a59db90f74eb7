"""Controller benchmarks: each FxLMS variant under each condition that breaks controllers in a gearbox,
every measure beside the theory that predicts it (:func:`controller_benchmark`).

Variants and conditions are registries (:mod:`avc.studies.controller_registry`, re-exported here): dicts
of named frozen records (:class:`Variant`, :class:`Condition`) that say how to configure a run, never a
chain of ifs. ``variant_registry()`` and ``condition_registry()`` return fresh copies of the built-in
entries; add your own and pass the dict.

Every cell is one closed-loop run on the rotor (:func:`avc.studies.fxlms.fxlms_case`) at the variant's
step size, fixed once on the exact model (``mu_fraction`` of the bound) and kept under every condition:
the controller is designed once and the conditions degrade it. Units: SI, Hz, dB, s as named.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from avc import checks
from avc.errors import InputError
from avc.studies import controller_theory as theory
from avc.studies.controller_registry import (  # noqa: F401 (the registry, re-exported)
    DEFAULT_CONDITIONS, DEFAULT_VARIANTS, INF, MODEL_KINDS, NOT_COVERED, QUICK_CONDITIONS, QUICK_VARIANTS, Condition,
    Variant, _check_condition, _check_variant, _pick, condition_registry, variant_registry)
from avc.studies.controller_updates import UPDATES, Update  # noqa: F401 (Update re-exported)


@dataclass(frozen=True)
class BenchmarkCell:
    """One variant under one condition. ``applies`` False: the condition does not act on this variant
    (a model error on an identified model); its measures are then None.

    Measures: ``converged_s`` (the engine's rule: within 1 dB of the final level), ``tau_fit_s`` (the
    time constant of a straight line fitted to the line envelope in dB over its decay,
    :func:`avc.studies.controller_theory.fit_time_constant`), ``attenuation_db`` (steady, line 1, sensor
    0), ``misadjustment`` (the physical error's power over the steady tail divided by the sensor noise's:
    the excess mean square error over the minimum one, conditions with sensor noise only), ``force_peak_n``, ``force_rms_n`` (steady tail, all actuators), ``power_va`` (apparent
    power of the stacks, summed over lines and actuators; None without one), ``diverged`` and
    ``diverged_at_s``; ``grew`` (the envelope ends at or above the uncontrolled line and still rises:
    ``late_slope_db_per_s``, the slope of its second half, > 0); ``approach_slope_db_per_s``: the slope over
    the second half of the window-to-window change of the line's complex amplitude, ``|X_(m+1) - X_m|`` in dB
    (negative: the line settles on a fixed point, whatever its level; positive: it moves ever faster, the loop
    is unstable), None with ``settled`` True when that change is down at round-off (constant speed only);
    ``rms_attenuation_db`` (the RMS of the uncontrolled over the controlled
    physical error, steady tail: it does not miss a residual that drifts off the line). Theory: ``tau_small_mu_s`` 1/(a cos phi + mu beta), ``tau_eigen_s`` from the exact
    loop's eigenvalue, ``attenuation_theory_db`` the leak's closed form (narrowband, constant speed,
    model from the plant; a cell whose loop changes during the run: before the change, at the first line).

    After a change during the run (a mesh step, a drift; None otherwise): ``change_s`` its start;
    ``model_error_rho`` and ``model_error_psi_deg`` the model error it leaves the given model,
    S_after / Shat = rho e^{j psi} at line 1, sensor 0, actuator 0 (an identified model has its own error); measured ``tau_after_fit_s`` (the envelope's fit after the change) and
    ``recovered_after_s`` (from its peak after the change to RECOVERY_DB below it); theory
    ``tau_after_theory_s`` 1 / (a rho cos psi + mu beta) (one channel), ``tau_after_eigen_s`` from the exact
    loop's adaptation pole on the plant and lines after the change (with the leak) and ``recovered_theory_s``
    (RECOVERY_DB / 8.69 of the exact, else the small-mu, time constant); a leak's ``attenuation_theory_db``
    is then that of the paths after the change (the steady tail lies after it);
    the modified update adds ``tau_path_s``, the time constant of its model's start-up
    transient (:func:`avc.studies.controller_theory.tail_time_constant`): its envelope is predicted to decay
    with the slower of that and ``tau_eigen_s``."""

    variant: str
    condition: str
    applies: bool = True
    mu: float | None = None
    mu_max: float | None = None
    leak: float | None = None
    converged_s: float | None = None
    tau_fit_s: float | None = None
    tau_small_mu_s: float | None = None
    tau_eigen_s: float | None = None
    tau_path_s: float | None = None
    attenuation_db: float | None = None
    attenuation_theory_db: float | None = None
    misadjustment: float | None = None
    misadjustment_theory: float | None = None
    force_peak_n: float | None = None
    force_rms_n: float | None = None
    power_va: float | None = None
    diverged: bool = False
    diverged_at_s: float | None = None
    grew: bool = False
    late_slope_db_per_s: float | None = None
    approach_slope_db_per_s: float | None = None
    settled: bool = False
    rms_attenuation_db: float | None = None
    change_s: float | None = None
    recovered_after_s: float | None = None
    recovered_theory_s: float | None = None
    tau_after_fit_s: float | None = None
    tau_after_theory_s: float | None = None
    tau_after_eigen_s: float | None = None
    model_error_rho: float | None = None
    model_error_psi_deg: float | None = None
    verdict: str = ""
    curve_t_s: tuple = ()
    curve_db: tuple = ()


MEASURES = ("converged_s", "tau_fit_s", "attenuation_db", "misadjustment", "force_peak_n", "force_rms_n",
            "power_va")


@dataclass(frozen=True)
class EdgeResult:
    """The robustness edge of one variant: the phase error [deg] between the last that converged
    (``converged_deg``) and the first that did not (``diverged_deg``) by bisection of runs, beside the
    exact loop's edge (``theory_deg``, where its spectral radius reaches 1), at the variant's leak ``leak``
    (beta; 0: none)."""

    variant: str
    edge_deg: float | None
    converged_deg: float | None
    diverged_deg: float | None
    theory_deg: float | None
    runs: int
    bracket_deg: tuple = (60.0, 120.0)   # the phase errors [deg] the bisection started from
    leak: float = 0.0


@dataclass(frozen=True, eq=False)
class ControllerBenchmark:
    """The result of :func:`controller_benchmark`: ``cells`` in matrix order (variants outer), the
    ``edges``, the ``settings``, the ``variants`` and ``conditions`` used (as dicts) and ``not_covered``.
    ``timing`` (cost per cell, samples per second) is kept apart from :meth:`to_json`, whose text is
    the same for the same matrix."""

    settings: dict
    variants: tuple
    conditions: tuple
    cells: tuple
    edges: tuple
    not_covered: tuple
    timing: dict = field(repr=False, default_factory=dict)

    def cell(self, variant: str, condition: str) -> BenchmarkCell:
        for c in self.cells:
            if c.variant == variant and c.condition == condition:
                return c
        raise InputError(f"no cell ({variant}, {condition})", parameter="variant")

    def grid(self, measure: str) -> np.ndarray:
        """(variants, conditions) of ``measure`` (NaN where None)."""
        vn = [v["name"] for v in self.variants]
        cn = [c["name"] for c in self.conditions]
        out = np.full((len(vn), len(cn)), np.nan)
        for c in self.cells:
            v = getattr(c, measure)
            if v is not None:
                out[vn.index(c.variant), cn.index(c.condition)] = float(v)
        return out

    def to_dict(self) -> dict:
        from avc.io import to_jsonable

        return to_jsonable(dict(settings=self.settings, variants=list(self.variants), conditions=list(self.conditions),
                                cells=[asdict(c) for c in self.cells], edges=[asdict(e) for e in self.edges],
                                not_covered=list(self.not_covered)))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False, sort_keys=True)

    def __repr__(self) -> str:
        return (f"ControllerBenchmark(variants={len(self.variants)}, conditions={len(self.conditions)}, "
                f"cells={len(self.cells)}, diverged={sum(c.diverged for c in self.cells)})")


# ------------------------------------------------------------------------------------------- cells

def _end_level_db(level_db):
    """The envelope's mean power over its last 10 % of windows [dB] (None: too short)."""
    y = level_db[np.isfinite(level_db)]
    k = max(len(y) // 10, 1)
    return None if len(y) < 4 else 10 * math.log10(float(np.mean(10 ** (y[-k:] / 10))))


def _late_slope(t_s, level_db):
    """The slope [dB/s] of a straight line fitted to the second half of the envelope (None: too short)."""
    ok = np.isfinite(level_db)
    t, y = t_s[ok], level_db[ok]
    h = len(t) // 2
    if len(t) - h < 3:
        return None
    return float(np.polyfit(t[h:], y[h:], 1)[0])


SETTLED_REL = 1e-9    # a window-to-window change of the line below this fraction of the first window's line: settled


def _approach(r, base_hz: float, line_t_s) -> tuple:
    """(approach slope [dB/s] or None, settled) of line 1 at sensor 0 (constant speed, no sensor noise): the
    complex amplitude X_m of each envelope window (whole periods of the decimated error record), and the
    straight line through 20 log10 ``|X_(m+1) - X_m|`` over their second half. A stable loop's X_m nears its fixed
    point at the rate of its slowest pole, a leaky loop's too though that point is not the optimum. X_m is the
    least-squares fit of a cos + b sin on the window, exact for a steady tone whatever the window's few samples
    cover of its last period (a single-bin DFT there jitters by about 1/n of the line: a floor that hides the
    approach of a loop whose line stays, as a leaky one's does)."""
    t = np.asarray(r.t_dec_s, dtype=float)
    if r.diverged or len(t) < 8 or len(line_t_s) < 8:
        return None, False
    periods = max(int(round((line_t_s[1] - line_t_s[0]) * base_hz)), 1)
    X = _window_phasors(np.asarray(r.e_dec, dtype=float)[:, 0], 2 * np.pi * base_hz * t, periods)
    step = np.abs(np.diff(X))
    h = len(step) // 2
    if len(step) - h < 3:
        return None, False
    if float(np.max(step[h:])) <= SETTLED_REL * max(abs(X[0]), 1e-300):
        return None, True
    tc = np.arange(len(step)) * periods / base_hz
    y = 20.0 * np.log10(np.maximum(step[h:], 1e-300))
    return float(np.polyfit(tc[h:], y, 1)[0]), False


def _window_phasors(y, phase, periods: int) -> np.ndarray:
    """X_m = a - j b of the least-squares a cos(phase) + b sin(phase) on each window of ``periods`` whole
    periods (:func:`avc.engine.metrics.period_windows`, as the envelope's) that holds more than two samples."""
    from avc.engine.metrics import period_windows

    start, stop = period_windows(phase, periods)
    keep = stop > start + 2
    start, stop = start[keep], stop[keep]
    c, s_ = np.cos(phase), np.sin(phase)
    # reduceat's sum i runs to start i + 1; its last runs on to the record's end, past its window: left out
    cc, ss, cs, yc, ys = (np.add.reduceat(v, start)[:-1] if len(start) > 1 else np.zeros(0)
                          for v in (c * c, s_ * s_, c * s_, y * c, y * s_))
    det = cc * ss - cs * cs
    a = (yc * ss - ys * cs) / det
    bb = (ys * cc - yc * cs) / det
    return a - 1j * bb


def _rms_db(r):
    if r.diverged or not r.rms_residual_m_s2 or not r.rms_uncontrolled_m_s2:
        return None
    return 20.0 * math.log10(r.rms_uncontrolled_m_s2 / r.rms_residual_m_s2)


def _round(x, digits=12):
    """A float rounded to ``digits`` significant digits (the JSON stays the same across BLAS orders)."""
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x) or x == 0.0:
        return x if math.isfinite(x) else None
    return float(f"{x:.{digits}g}")


def _paths(rl, f_lines, dc):
    """S (K, J, H) at the lines, from the rotor loop's plant."""
    from avc.engine.paths import secondary_path

    return np.moveaxis(np.asarray(secondary_path(rl.plant, list(f_lines), dc)), 0, -1)


def run_cell(scn, variant: Variant, condition: Condition, settings: dict, mu=None, leak=None) -> dict:
    """One cell as a dict of :class:`BenchmarkCell`'s fields (``mu`` None: the variant's fraction of the
    bound; ``leak`` None: from ``variant.leak_db`` and the exact path)."""
    from avc.engine.rotor import rotor_loop
    from avc.studies.fxlms import fxlms_case

    concept = variant.concept or settings["concept"]
    if condition.perturbs_model and variant.model != "exact":
        return asdict(BenchmarkCell(variant.name, condition.name, applies=False,
                                    verdict="not applicable: the model is identified, not given"))
    te = scn.time.te_harmonics_m
    if variant.harmonics > len(te) or any(a == 0 for a in te[:variant.harmonics]):
        return asdict(BenchmarkCell(variant.name, condition.name, applies=False,
                                    verdict=f"not applicable: the scenario's TE excites {len(te)} harmonic(s) "
                                            f"(time.te_harmonics_m), the variant controls {variant.harmonics}"))
    mesh_hz, duration_s = settings["mesh_hz"], settings["duration_s"]
    mesh_end = None if condition.runup_ratio is None else mesh_hz * condition.runup_ratio
    t_change = condition.change_at * duration_s if condition.changes_during_run else None
    step = None if condition.mesh_step_ratio is None else (t_change, mesh_hz * condition.mesh_step_ratio)
    rl = rotor_loop(scn, concept, mesh_hz, duration_s, None, mesh_end, mesh_step=step)
    dc = scn.time.delay_samples
    f_lines = np.arange(1, variant.harmonics + 1) * (mesh_end or mesh_hz)    # (a step: the lines before it)
    s = _paths(rl, f_lines, dc)
    if leak is None:
        leak = 0.0 if variant.leak_db is None else theory.leak_for_attenuation(variant.leak_db, abs(s[0, 0, 0]))
    pert = (1.0 + condition.gain_error) * np.exp(-1j * math.radians(condition.phase_error_deg))
    kw = dict(mesh_hz=mesh_hz, harmonics=variant.harmonics, duration_s=duration_s, form=variant.form,
              taps=variant.taps if variant.form == "fir" else None, normalized=variant.normalized, leak=float(leak),
              model=variant.model, snr_ref_db=condition.snr_ref_db, snr_err_db=condition.snr_err_db,
              seed=settings["seed"], mesh_hz_end=mesh_end, keep_result=True, allow_large=True, mesh_step=step,
              drift=condition.drift(duration_s))
    kw.update(UPDATES[variant.update].run_kw)
    if mu is None:
        kw["mu_fraction"] = variant.mu_fraction
    else:
        kw.update(mu=float(mu), check_stability=False)
    if condition.gain_error != 0.0:      # the perturbed model as given gains (the study's model has no gain key)
        kw["model_response"] = s * pert
    else:
        kw["model_phase_error_deg"] = condition.phase_error_deg
    js, r = fxlms_case(scn, concept, **kw)
    line_t, line_db = np.asarray(r.line_t_s, dtype=float), np.asarray(r.line_db[0], dtype=float)
    unc = js["uncontrolled_db"][0]
    before = line_t < t_change if t_change is not None else slice(None)   # the first convergence only
    fit = theory.fit_time_constant(line_t[before], line_db[before], start_db=unc) if not r.diverged else \
        theory.EnvelopeFit(None, None, 0, None, None)
    late = _late_slope(line_t, line_db)
    approach, settled = _approach(r, mesh_hz, line_t) if mesh_end is None else (None, False)
    end = _end_level_db(line_db)
    # grew: the envelope ends above the uncontrolled line and still rises, judged on its short windows:
    # the single-bin attenuation over the whole tail understates a residual that has drifted off the
    # line, as one near the edge does (a leaky loop that dips below its level and climbs back does not grow)
    grew = bool(r.diverged or late is None or end is None or (late > 0.0 and end >= unc))
    tail_f = np.asarray(r.tail_f, dtype=float)
    f_rms = float(np.sqrt(np.mean(np.sum(tail_f ** 2, axis=1)))) if len(tail_f) and not r.diverged else None
    if "actuators" in js:
        f_peak = max(a["force_peak_n"] for a in js["actuators"])
        pw = js["totals"]["power_va"]
    else:
        f_peak, pw = js["force_peak_n"], js["power_va"]
    power = None if pw is None or r.diverged or not any(p is not None for p in pw) else float(sum(pw))
    mis = None
    if math.isfinite(condition.snr_err_db) and not r.diverged:
        e_phys = np.asarray(r.tail_e, dtype=float)[:, 0]
        m2 = np.asarray(r.tail_e_measured, dtype=float)[:, 0] - e_phys
        mis = float(np.mean(e_phys ** 2) / max(float(np.mean(m2 ** 2)), 1e-300))
    cell = BenchmarkCell(variant.name, condition.name, mu=js["mu"], mu_max=js["mu_max"], leak=float(leak),
                         converged_s=js["converged_s"], tau_fit_s=fit.tau_s,
                         attenuation_db=None if r.diverged else js["attenuation_db"][0], misadjustment=mis,
                         force_peak_n=None if r.diverged else f_peak, force_rms_n=f_rms, power_va=power,
                         diverged=bool(r.diverged), diverged_at_s=js["diverged_at_s"], grew=grew,
                         late_slope_db_per_s=late, approach_slope_db_per_s=approach, settled=settled,
                         rms_attenuation_db=_rms_db(r), verdict=js["verdict"],
                         curve_t_s=tuple(_round(x, 9) for x in line_t), curve_db=tuple(_round(x, 9) for x in line_db))
    if variant.form == "narrowband" and variant.model == "exact" and mesh_end is None:
        cell = replace(cell, **_theory(rl, s, s * pert, js["mu"], variant, condition, float(leak), dc, mesh_hz))
    if t_change is not None:
        cell = replace(cell, **_after_change(scn, rl, condition, variant, pert, js["mu"], float(leak), dc,
                                             t_change, line_t, line_db, r.diverged))
    return {k: (_round(v) if isinstance(v, float) else v) for k, v in asdict(cell).items()}


RECOVERY_DB = 20.0   # re-convergence after a change: the line this far below its peak after the change


def _after_change(scn, rl, condition, variant, pert, mu, leak, dc, t_change, line_t, line_db, diverged) -> dict:
    """The re-convergence after a mesh step or a drift, beside the narrowband theory with the loop's model
    error after the change: S_after / Shat = rho e^{j psi} at the lines (the step: the model scheduled on the
    tachometer, psi = 0 at the new lines; the drift: S_after / S_before, the model staying nominal); the
    small-mu time constant 1 / (a rho cos psi + mu beta), a = mu_eff |Shat|^2 / 2 (line 1, one channel), and
    -1 / ln(rho_a) of the exact loop's adaptation pole on the plant and lines after the change (its leak too)."""
    from avc.engine.drift import rotor_changes
    from avc.engine.paths import secondary_path

    duration_s = float(rl.drive.n_samples / rl.drive.fs_hz)
    f_after = np.arange(1, variant.harmonics + 1) * float(rl.drive.base_hz[-1])
    plant_after = rl.plant
    if condition.drift_parameter is not None:
        plant_after = rotor_changes(scn, rl, condition.drift(duration_s))[-1].plant
    s_after = np.moveaxis(np.asarray(secondary_path(plant_after, list(f_after), dc)), 0, -1)    # (K, J, H)
    shat = _paths(rl, f_after, dc) * pert            # the controller's model at the lines after the change
    ratio = complex(s_after[0, 0, 0] / shat[0, 0, 0]) * complex(pert)
    out = dict(change_s=float(t_change), model_error_rho=abs(ratio),
               model_error_psi_deg=math.degrees(math.atan2(ratio.imag, ratio.real)))
    if variant.form == "narrowband" and variant.model == "exact":
        # the FxLMS closed forms of a cell (UPDATES["fxlms"]) on the plant and lines after the change; a leak's
        # attenuation is then that of the paths after it (the steady tail lies after the change)
        th = UPDATES["fxlms"].theory(replace(rl, plant=plant_after), s_after, shat, mu, variant, condition, leak, dc,
                                     float(rl.drive.base_hz[-1]))
        for before, after in (("tau_small_mu_s", "tau_after_theory_s"), ("tau_eigen_s", "tau_after_eigen_s"),
                              ("attenuation_theory_db", "attenuation_theory_db")):
            if before in th:
                out[after] = th[before]
        tau = out.get("tau_after_eigen_s") or out.get("tau_after_theory_s")
        if tau is not None:
            out["recovered_theory_s"] = tau * RECOVERY_DB / theory.LOG10_E_DB
    if diverged:
        return out
    after = line_t > t_change + condition.drift_span * duration_s
    t, y = line_t[after], line_db[after]
    if len(t) < 4:
        return out
    fit = theory.fit_time_constant(t, y, final_db=_end_level_db(y))
    out["tau_after_fit_s"] = fit.tau_s
    i_peak = int(np.argmax(y[:max(len(y) // 5, 1)]))
    down = np.nonzero(y[i_peak:] <= y[i_peak] - RECOVERY_DB)[0]
    if down.size:
        out["recovered_after_s"] = float(t[i_peak + down[0]] - t[i_peak])
    return out


def _theory(rl, s, shat, mu, variant, condition, leak, dc, f_hz) -> dict:
    """The theory of one cell, by the variant's update (:data:`UPDATES`), at mesh frequency ``f_hz`` (a cell
    whose loop changes during the run: before the change)."""
    return UPDATES[variant.update].theory(rl, s, shat, mu, variant, condition, leak, dc, f_hz)


def edge_search(scn, variant: Variant, settings: dict, mu: float, lo_deg: float = 60.0, hi_deg: float = 120.0,
                tol_deg: float = 1.0, run=None, theory: bool = True, leak: float = 0.0) -> EdgeResult:
    """The phase error at which ``variant`` stops converging at step size ``mu`` (and leak beta ``leak``), by
    bisection of runs, beside the exact loop's edge (``theory``). A run fails when it diverged, or when its
    line neither settled to round-off nor nears a fixed point (``approach_slope_db_per_s`` >= 0): the edge
    runs have no noise, so that slope's sign is the sign of the slowest pole's growth, also for a leaky loop,
    whose fixed point is not the optimum and whose envelope may rise onto it. ``run(condition) -> cell dict``
    (default :func:`run_cell`)."""
    run = run or (lambda cond: run_cell(scn, variant, cond, settings, mu=mu, leak=leak))
    n = 0

    def grows(phi):
        nonlocal n
        n += 1
        cell = run(Condition(f"edge-{phi:g}", phase_error_deg=float(phi)))
        if cell["diverged"]:
            return True
        if cell.get("settled"):
            return False
        slope = cell["approach_slope_db_per_s"]
        return bool(slope is None or slope >= 0.0)

    lo, hi = float(lo_deg), float(hi_deg)
    edge_th = _theory_edge(scn, variant, settings, mu, leak) if theory else None
    if UPDATES[variant.update].edge_centred and edge_th is not None:   # the same width, about the theory's edge
        width = hi - lo
        lo = min(max(edge_th - 0.5 * width, 0.0), 180.0 - width)
        hi = lo + width
    bracket = (_round(lo), _round(hi))
    if grows(lo) or not grows(hi):
        return EdgeResult(variant.name, None, None, None, edge_th, n, bracket, _round(leak))
    while hi - lo > tol_deg:
        mid = 0.5 * (lo + hi)
        if grows(mid):
            hi = mid
        else:
            lo = mid
    return EdgeResult(variant.name, _round(0.5 * (lo + hi)), _round(lo), _round(hi), edge_th, n, bracket,
                      _round(leak))


def _theory_edge(scn, variant, settings, mu, leak=0.0):
    """The exact loop's edge [deg] (narrowband, model from the plant, the leak ``leak`` = beta), or None."""
    if variant.form != "narrowband" or variant.model != "exact":
        return None
    from avc.engine.arrays import loop_arrays
    from avc.engine.rotor import rotor_loop

    rl = rotor_loop(scn, variant.concept or settings["concept"], settings["mesh_hz"], settings["duration_s"])
    dc = scn.time.delay_samples
    f_lines = np.arange(1, variant.harmonics + 1) * settings["mesh_hz"]
    s = _paths(rl, f_lines, dc)
    arrays = loop_arrays(rl.plant, rl.displacement_outputs)
    om = 2 * np.pi * f_lines / rl.plant.fs_hz
    mu_eff = theory.effective_mu(mu, variant.normalized, float(np.sum(np.abs(s) ** 2)))
    return _round(UPDATES[variant.update].edge_theory(arrays, om, s, mu_eff, dc, 1.0 - mu * leak), 6)


# ------------------------------------------------------------------------------------------ matrix

def _cell_job(scn, variant, condition, settings, mu, leak):
    """One cell in a worker: (cell dict, seconds). Module level, so it pickles by name."""
    t0 = time.perf_counter()
    out = run_cell(scn, variant, condition, settings, mu=mu, leak=leak)
    return out, time.perf_counter() - t0


def cell_id(scn, variant: Variant, condition: Condition, settings: dict) -> str:
    """The cell's stable id: :func:`avc.sweep.case_id` of everything it depends on."""
    from avc.sweep import case_id

    return case_id({"variant": asdict(variant), "condition": asdict(condition), "settings": settings,
                    "scenario": _scenario_digest(scn)})


def _scenario_digest(scn) -> str:
    import hashlib

    from avc.io import to_jsonable

    return hashlib.sha256(json.dumps(to_jsonable(asdict(scn)), sort_keys=True, default=str).encode()).hexdigest()[:16]


def controller_benchmark(scn, variants=None, conditions=None, *, quick: bool = False, concept: str = "c4",
                         mesh_hz: float = 300.0, duration_s: float | None = None, seed: int = 0, edges: bool = True,
                         edge_tol_deg: float | None = None, journal=None, resume: bool = False, workers: int | None = None,
                         executor=None, progress=None) -> ControllerBenchmark:
    """Every variant under every condition on the rotor, each measure beside its theory.

    Parameters
    ----------
    scn : avc.scenario.Scenario
    variants, conditions : sequence of names or records, or a dict name -> record, optional
        From :func:`variant_registry` / :func:`condition_registry` (default: all of them; ``quick``: a
        small matrix, QUICK_VARIANTS x QUICK_CONDITIONS). "nominal" is always run first: it fixes each
        variant's step size and leak, kept under the other conditions.
    quick : bool
        The small matrix, 0.5 s runs and a 2.5 deg edge tolerance (default 2 s and 1 deg).
    concept : str
        The actuator of the variants that do not name their own.
    mesh_hz : float
        Mesh frequency [Hz] (the start of a run-up).
    duration_s : float, optional
        Simulated time per cell [s].
    seed : int
        Seeds every random signal (noise, probes).
    edges : bool
        Find the robustness edge (phase error) of each single-channel narrowband variant with the model
        given (leaky or not), by bisection.
    edge_tol_deg : float, optional
        The bisection's final bracket [deg].
    journal : path, optional
        A JSON-lines file (:class:`avc.sweep.Journal`) that gets one line per finished cell and per
        edge run; with ``resume`` the cells and edge runs already in it are taken from it, not run again.
    resume : bool
    workers : int, optional
        Run the cells on this many local processes (:func:`avc.sweep.local_pool`; default: in this process).
    executor : concurrent.futures.Executor, optional
        Run the cells on it instead (a Dask ``client.get_executor()``, a pool of your own).
    progress : callable, optional
        ``progress(1, label=...)`` after each cell and each edge run.

    Returns
    -------
    ControllerBenchmark

    Examples
    --------
    >>> import avc
    >>> b = avc.controller_benchmark(avc.load_scenario(), ["fxlms-nb"], ["nominal", "phase-60"], quick=True,
    ...                              edges=False)
    >>> b.cell("fxlms-nb", "phase-60").diverged
    False
    """
    from avc.engine.rotor import check_scenario, parse_concepts

    check_scenario(scn)
    quick = checks.flag(quick, "quick")
    vs = _pick(variants, DEFAULT_VARIANTS, "variants", Variant, QUICK_VARIANTS if quick else tuple(DEFAULT_VARIANTS))
    cs = _pick(conditions, DEFAULT_CONDITIONS, "conditions", Condition,
               QUICK_CONDITIONS if quick else tuple(DEFAULT_CONDITIONS))
    for v in vs:
        _check_variant(v)
        parse_concepts(v.concept or concept)
    for c in cs:
        _check_condition(c)
    if "nominal" not in [c.name for c in cs]:
        cs.insert(0, DEFAULT_CONDITIONS["nominal"])
    elif cs[0].name != "nominal":
        cs.insert(0, cs.pop([c.name for c in cs].index("nominal")))
    if cs[0].perturbs_model or cs[0].runup_ratio is not None or cs[0].changes_during_run:
        raise InputError("conditions: 'nominal' must leave the loop as it is", parameter="conditions")
    parse_concepts(concept)
    mesh_hz = checks.number(mesh_hz, "mesh_hz", 0.0, scn.time.fs_hz / 2, lo_open=True, hi_open=True, unit="Hz")
    duration_s = checks.number((0.5 if quick else 2.0) if duration_s is None else duration_s, "duration_s", 0.0,
                               60.0, lo_open=True, unit="s")
    seed = checks.seed(seed)
    edges = checks.flag(edges, "edges")
    edge_tol_deg = checks.number((2.5 if quick else 1.0) if edge_tol_deg is None else edge_tol_deg, "edge_tol_deg",
                                 0.0, 60.0, lo_open=True, unit="deg")
    resume = checks.flag(resume, "resume")
    workers = checks.optional(checks.count, workers, "workers", 1)
    checks.callback(progress)
    if executor is not None and workers is not None:
        raise InputError("workers: give workers or an executor, not both", parameter="workers")
    settings = dict(concept=concept, mesh_hz=float(mesh_hz), duration_s=float(duration_s), seed=int(seed),
                    quick=quick)
    run_settings = {k: v for k, v in settings.items() if k != "quick"}
    ids = {(v.name, c.name): cell_id(scn, v, c, run_settings) for v in vs for c in cs}
    nominal_ids = {ids[(v.name, cs[0].name)] for v in vs}
    done, done_edges = _open_journal(journal, resume, set(ids.values()), nominal_ids)
    timing = {}
    t_wall = time.perf_counter()
    out_edges = []
    with _Runner(journal, workers, executor) as runner:
        first = [(v, cs[0], None, None) for v in vs]
        nominal = runner.run(scn, first, run_settings, ids, done, timing, progress)
        rest = []
        for v in vs:
            nom = nominal[(v.name, "nominal")]
            rest += [(v, c, nom["mu"], nom["leak"]) for c in cs[1:]]
        cells = {**nominal, **runner.run(scn, rest, run_settings, ids, done, timing, progress)}
        for v in (vs if edges else ()):
            nom = cells[(v.name, "nominal")]
            if not _has_edge(v) or not nom["applies"]:
                continue
            nid = ids[(v.name, "nominal")]
            out_edges.append(edge_search(
                scn, v, run_settings, nom["mu"], tol_deg=edge_tol_deg, leak=nom["leak"],
                run=lambda cond, v=v, nom=nom, nid=nid: runner.edge_run(scn, v, cond, run_settings, nom, nid,
                                                                         done_edges, progress)))
    timing["wall_s"] = time.perf_counter() - t_wall
    n_samples = int(round(duration_s * scn.time.fs_hz))
    ran = [t for k, t in timing.items() if isinstance(k, tuple)]
    timing_out = dict(wall_s=timing["wall_s"], cells_run=len(ran), cells_resumed=len(ids) - len(ran),
                      samples_per_cell=n_samples,
                      samples_per_s=(n_samples * len(ran) / sum(ran)) if ran and sum(ran) > 0 else None,
                      cells_per_min=(60.0 * len(ran) / timing["wall_s"]) if ran else None,
                      per_cell_s={f"{k[0]}|{k[1]}": _round(t, 4) for k, t in timing.items() if isinstance(k, tuple)})
    return ControllerBenchmark(settings=settings, variants=tuple(asdict(v) for v in vs),
                               conditions=tuple(asdict(c) for c in cs),
                               cells=tuple(BenchmarkCell(**cells[(v.name, c.name)]) for v in vs for c in cs),
                               edges=tuple(out_edges), not_covered=NOT_COVERED, timing=timing_out)


def _has_edge(v: Variant) -> bool:
    """The variants whose edge is searched: narrowband, one actuator, the model given (a leaky loop's too:
    the edge test reads the approach to its fixed point, not its level)."""
    return v.form == "narrowband" and v.model == "exact" and not (v.concept and "+" in v.concept)


def edge_run_id(nominal_id: str, phase_error_deg: float) -> str:
    """The journal id of one edge run: its variant's nominal cell (which fixes mu and the leak) and its phase error."""
    from avc.sweep import case_id

    return case_id({"edge_of": nominal_id, "phase_error_deg": float(phase_error_deg)})


def _open_journal(journal, resume, valid_ids, nominal_ids) -> tuple:
    """The cells and the edge runs already in ``journal`` by id (resume), after the checks of the file. A
    line that is neither a cell of this matrix nor an edge run of one of its nominal cells refuses it."""
    from pathlib import Path

    from avc.sweep import read_journal

    if journal is None:
        if resume:
            raise InputError("resume: give the journal to resume from", parameter="resume")
        return {}, {}
    p = Path(journal)
    if p.exists() and p.stat().st_size and not resume:
        raise InputError(f"journal: {p} exists and is not empty; resume it or give another file", parameter="journal")
    if not resume or not p.exists():
        return {}, {}
    records, _ = read_journal(p)
    cells, edges = {}, {}
    for cid, rec in records.items():
        if rec.get("edge_of") in nominal_ids:
            edges[cid] = rec["cell"]
        elif cid in valid_ids and "edge_of" not in rec:
            cells[cid] = rec["cell"]
        else:
            raise InputError(f"resume: {p} has case {cid} that is not in this matrix; give another journal",
                             parameter="resume")
    return cells, edges


class _Runner:
    """Runs cells in this process, on a local pool or on a given executor, appending each finished one
    to the journal."""

    def __init__(self, journal, workers, executor):
        self.journal_path, self.workers, self.executor = journal, workers, executor
        self.journal, self.pool = None, None

    def __enter__(self):
        from avc.sweep import Journal, read_journal

        if self.journal_path is not None:
            _, valid = read_journal(self.journal_path) if _exists(self.journal_path) else ({}, 0)
            self.journal = Journal(self.journal_path, valid)
        if self.executor is None and self.workers and self.workers > 1:
            from avc.sweep import local_pool, start_pool

            self.pool = local_pool(self.workers)
            start_pool(self.pool, self.workers)
        return self

    def __exit__(self, *exc):
        if self.journal is not None:
            self.journal.close()
        if self.pool is not None:
            from avc.sweep import terminate_pool

            if exc[0] is None:
                self.pool.shutdown(wait=True)
            else:                    # interrupted: stop the workers now (the journal holds what finished)
                terminate_pool(self.pool)
        return False

    def _record(self, key, cid, case, cell, seconds, out, timing, progress):
        if self.journal is not None:
            self.journal.append({"id": cid, "case": case, "cell": cell})
        out[key] = cell
        timing[key] = seconds
        if progress is not None:
            progress(1, label=f"{key[0]} / {key[1]}")

    def edge_run(self, scn, variant, cond, settings, nom, nominal_id, done_edges, progress) -> dict:
        """One run of an edge bisection, from the journal if it holds it, else run and journalled."""
        eid = edge_run_id(nominal_id, cond.phase_error_deg)
        label = f"edge {variant.name} {cond.phase_error_deg:g} deg"
        if eid in done_edges:
            cell = done_edges[eid]
            label += " (journal)"
        else:
            cell = run_cell(scn, variant, cond, settings, mu=nom["mu"], leak=nom["leak"])
            if self.journal is not None:
                self.journal.append({"id": eid, "edge_of": nominal_id, "cell": cell, "case": _case(variant, cond)})
        if progress is not None:
            progress(1, label=label)
        return cell

    def run(self, scn, jobs, settings, ids, done, timing, progress) -> dict:
        out, todo = {}, []
        for v, c, mu, leak in jobs:
            key = (v.name, c.name)
            cid = ids[key]
            if cid in done:
                out[key] = done[cid]
                if progress is not None:
                    progress(1, label=f"{key[0]} / {key[1]} (journal)")
            else:
                todo.append((key, cid, v, c, mu, leak))
        pool = self.executor or self.pool
        if pool is None:
            for key, cid, v, c, mu, leak in todo:
                cell, sec = _cell_job(scn, v, c, settings, mu, leak)
                self._record(key, cid, _case(v, c), cell, sec, out, timing, progress)
            return out
        from concurrent.futures import as_completed

        futs = {pool.submit(_cell_job, scn, v, c, settings, mu, leak): (key, cid, v, c) for key, cid, v, c, mu, leak
                in todo}
        try:
            for fut in as_completed(futs):
                key, cid, v, c = futs[fut]
                cell, sec = fut.result()
                self._record(key, cid, _case(v, c), cell, sec, out, timing, progress)
        finally:
            for fut in futs:
                fut.cancel()
        return out


def _case(variant, condition) -> dict:
    """A journal line's ``case``: the variant and the condition it ran, as JSON-ready dicts."""
    from avc.io import to_jsonable

    return to_jsonable({"variant": asdict(variant), "condition": asdict(condition)})


def _exists(path) -> bool:
    from pathlib import Path

    return Path(path).exists()


def matrix_size(variants=None, conditions=None, quick: bool = False, edges: bool = True,
                edge_tol_deg: float | None = None) -> int:
    """The number of runs :func:`controller_benchmark` makes with these arguments (the cells, with
    "nominal" added if missing, and the edge bisections' runs when no bracket end fails): for a
    progress bar's total."""
    vs = _pick(variants, DEFAULT_VARIANTS, "variants", Variant, QUICK_VARIANTS if quick else tuple(DEFAULT_VARIANTS))
    cs = _pick(conditions, DEFAULT_CONDITIONS, "conditions", Condition,
               QUICK_CONDITIONS if quick else tuple(DEFAULT_CONDITIONS))
    n_cond = len(cs) + (0 if "nominal" in [c.name for c in cs] else 1)
    tol = (2.5 if quick else 1.0) if edge_tol_deg is None else float(edge_tol_deg)
    per_edge = 2 + max(math.ceil(math.log2(60.0 / tol)), 0)
    n_edges = sum(1 for v in vs if _has_edge(v)) if edges else 0
    return len(vs) * n_cond + n_edges * per_edge
