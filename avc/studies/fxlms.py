"""The FxLMS studies on the rotor: one closed-loop run (:func:`fxlms_case`, a single concept or a
combination of actuators such as "c3+c4") and the noise-sensitivity sweep (:func:`noise_sweep`).

Each returns a JSON-ready dict (``fxlms_case(..., keep_result=True)`` also the engine's
:class:`avc.engine.result.ClosedLoopResult`); :func:`fxlms_study` wraps one run in a result object.
Units: SI inside; Hz, dB at the edge; torque concepts report the equivalent force T/R_g.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from avc import checks
from avc.engine.paths import model_override
from avc.engine.rotor import STACK, TORQUE, check_scenario, parse_concepts
from avc.errors import InputError, InputTypeError
from avc.threads import single_threaded
from avc.io import to_jsonable
from controllers.fxlms import FORMS
from plant.rotor import VARIANTS

CONCEPTS = ("c1_torque", "c1_force", "c2", "c3", "c4")
MODEL_KINDS = ("exact", "identified", "online")
DEFAULT_SNR_ERR_DB = 40.0     # error-sensor SNR of a default `avc fxlms` run, the same as `avc compare`


@dataclass(frozen=True, eq=False)
class FxLMSTimeSeries:
    """Every sample of one rotor run, for a user's own plots or a MATLAB script (``avc fxlms --out``
    writes it as fxlms.mat). Rows are samples (N = duration x fs), columns channels.

    ``t_s`` (N,) [s]; ``te_m`` (N, inputs): the transmission error driving the plant [m];
    ``disturbance`` (N, K): the error without control and without sensor noise (the primary path's
    response to the TE); ``error_uncontrolled`` (N, K): what the sensors would read without control
    (the disturbance plus the run's sensor noise); ``error_controlled`` (N, K): the physical error
    with control; ``error_measured`` (N, K): what the controller read (plus the sensor noise);
    ``drive`` (N, J): the actuator force or torque [N, N m] each sample (after any clamps). The sensors
    read accelerations: m/s^2, rad/s^2 for a rotation (``error_units``)."""

    t_s: np.ndarray
    te_m: np.ndarray
    disturbance: np.ndarray
    error_uncontrolled: np.ndarray
    error_controlled: np.ndarray
    error_measured: np.ndarray
    drive: np.ndarray
    sensors: tuple
    error_units: tuple
    actuators: tuple
    drive_units: tuple
    fs_hz: float

    def to_mat_dict(self) -> dict:
        """The arrays and names as ``scipy.io.savemat`` takes them (names as cell arrays of strings)."""
        cell = lambda xs: np.array(list(xs), dtype=object)  # noqa: E731  (MATLAB cell arrays)
        return {"t_s": self.t_s, "te_m": self.te_m, "disturbance": self.disturbance,
                "error_uncontrolled": self.error_uncontrolled, "error_controlled": self.error_controlled,
                "error_measured": self.error_measured, "drive": self.drive, "sensors": cell(self.sensors),
                "error_units": cell(self.error_units), "actuators": cell(self.actuators),
                "drive_units": cell(self.drive_units), "fs_hz": float(self.fs_hz)}


@dataclass(frozen=True, eq=False)
class FxLMSCase:
    """One run on the rotor: ``data`` (the JSON-ready dict of :func:`fxlms_case`), ``run`` (the
    engine's ClosedLoopResult with the histories) and, when asked for, ``time_series``
    (:class:`FxLMSTimeSeries`, every sample of the run)."""

    data: dict
    run: object
    time_series: FxLMSTimeSeries | None = None

    def to_json(self) -> str:
        return json.dumps(self.data, allow_nan=False)


# Upper bound of the FIR length: a run costs taps x samples, and at this length a run of the default
# duration stays well under a minute.
MAX_TAPS = 4096
DEFAULT_TAPS = 32          # the FIR form's length when taps is not given


def fxlms_study(scn, concept, *, time_series: bool = False, **kw) -> FxLMSCase:
    """:func:`fxlms_case` as a result object (same arguments); ``time_series``: also every sample of the
    run (:class:`FxLMSTimeSeries`, from a second pass of the same loop that records each sample: the
    run's figures stay those of the default decimated record)."""
    if time_series:
        return fxlms_case(scn, concept, time_series=True, **kw)
    js, r = fxlms_case(scn, concept, keep_result=True, **kw)
    return FxLMSCase(js, r)


def fir_taps(form: str, taps) -> int:
    """The FIR length of a run: ``taps`` (1..MAX_TAPS), or DEFAULT_TAPS when not given; the narrowband
    form has no taps and refuses them rather than ignore them."""
    if form == "narrowband" and taps is not None:
        raise InputError(f"taps: the narrowband form has no taps (two weights per line and actuator), got "
                         f"taps={taps}; give taps with form='fir' only", parameter="taps")
    return checks.count(DEFAULT_TAPS if taps is None else taps, "taps", 1, MAX_TAPS)


def rotor_run_work(rl, form: str, harmonics: int, taps: int, n_runs: int, allow_large: bool, inputs):
    """Check ``n_runs`` runs on the rotor loop ``rl`` against :mod:`avc.worklimits` (before the lines'
    tuple or any array of the run is made)."""
    from avc import worklimits

    p = rl.plant
    J, K = len(p.actuator_inputs), len(p.error_outputs)
    nw = taps if form == "fir" else 2 * harmonics
    est = worklimits.closed_loop(rl.drive.n_samples, p.n_blocks, len(p.disturbance_inputs) + J + K, nw, J * K,
                                 n_lines=harmonics, n_runs=n_runs, n_actuators=J, inputs=inputs)
    return worklimits.check(est, allow_large)


def _piezo(scn, r, j, hrr, voltage_limit_v):
    from avc.engine.piezo import piezo_from_result

    pz_p = scn.piezo
    return piezo_from_result(r, hrr, actuator=j, k_p_n_per_m=pz_p.stiffness_n_per_m, d33_m_per_v=pz_p.d33_m_per_v,
                             c0_f=pz_p.capacitance_f, k2=pz_p.coupling_k2,
                             v_max_v=2 * voltage_limit_v if voltage_limit_v is not None else pz_p.v_max_v,
                             stroke_max_m=pz_p.stroke_m)


@single_threaded
def fxlms_case(scn, concept, mesh_hz: float = 300.0, harmonics: int = 1, duration_s: float = 2.0,
               form: str = "narrowband", taps: int | None = None, mu=None, normalized: bool = False, leak=0.0,
               model: str = "exact", model_phase_error_deg: float = 0.0, snr_ref_db: float = math.inf,
               snr_err_db: float = math.inf, seed: int = 0, variant=None, keep_result: bool = False,
               force_limit_n: float = math.inf, voltage_limit_v: float | None = None,
               mesh_hz_end: float | None = None, check_stability: bool = True, track_model: bool = True,
               sensors=("housing",), mu_fraction: float | None = None, kernel=None,
               loop_radius: bool = True, allow_large: bool = False, model_response=None, time_series: bool = False,
               mesh_step=None, drift=None, modified: bool = False):
    """One closed-loop run on the rotor plant of ``concept`` (a concept, or a combination "c3+c4" of
    actuators driven together by one multichannel FxLMS). Returns the JSON-ready dict (and the
    ``ClosedLoopResult`` too if ``keep_result``). Keys: concept, variant, mesh_hz, fs_hz, harmonics,
    form, model, delay_samples, mu, mu_max, attenuation_db, residual_db, uncontrolled_db (lists per
    harmonic, dB re 1 m/s^2 peak, at the housing), force_n (steady amplitude per harmonic of the first
    actuator; torque as T/R_g), force_phase_deg, stroke_m, voltage_v, current_a, power_va, voltage_fd_v,
    td_vs_fd_db (null without a stack), converged_s (overall: the last line to converge; None if any
    line did not), converged_s_per_harmonic, not_converged_why (per harmonic), convergence_rule,
    saturated_at_end, residual_floor, residual_floor_db, diverged, diverged_at_s (a diverged run has null
    residual_db and attenuation_db; residual_before_stop_db holds the levels before the stop), verdict,
    within_limits, saturated, saturation, force_limit_n, voltage_limit_v, mesh_hz_end, model_tracking.
    A combination adds ``actuators`` (per actuator: concept, force_n per harmonic, voltage_v, current_a,
    power_va; null without a stack), ``totals`` (force_n: sum over actuators per harmonic; power_va) and
    ``leaks``; several ``sensors`` (the housing first, then rotor DOF names) add ``sensors`` (levels per
    sensor).

    ``taps``: the FIR form's length L (default 32); the narrowband form has no taps and refuses them.
    ``leak``: beta, or one per actuator ("an effort weight per actuator": the converged split minimises
    ``sum_k |e_k|^2 + sum_j beta_j |w_j|^2``). ``force_limit_n`` [N, or N m for c1_torque/c2]: force clamp.
    ``voltage_limit_v`` [V] (stack concepts): the dynamic stack voltage clamped to +-voltage_limit_v
    every sample (a 0..2 limit range about a bias of limit; 500 V is the stack's 0-1000 V range).
    ``mesh_hz_end`` [Hz]: linear run-up from ``mesh_hz``; metrics at the end of the ramp.
    ``mu_fraction``: the default mu as this fraction of the computed bound (default 0.3).
    ``loop_radius`` (a combination): report ``radius_at_default``, the loop's spectral radius at the
    default mu (mu_fraction of the bound, whatever ``mu`` the run takes): one dense eigenvalue problem, about
    twice as costly as the bound itself; null when False or when no bound could be computed.
    ``allow_large``: run even when the estimated time or memory is above :mod:`avc.worklimits`'
    limits (refused otherwise with the estimate, before anything large is allocated).
    ``time_series``: return an :class:`FxLMSCase` whose ``time_series`` holds every sample of the run
    (the same loop once more, recording each sample; the figures come from the first pass).
    ``mesh_step`` (t_step_s, mesh_hz_after): the mesh frequency steps at t_step_s (the model scheduled on the
    tachometer; metrics after the step). ``drift`` (:class:`avc.engine.drift.StiffnessDrift`): the physical
    plant's stiffness changes during the run, the controller's model and mu stay the nominal plant's.
    ``modified``: the modified FxLMS (narrowband, the model given: docs/fxlms.rst), at its own bound."""
    from avc.engine.loop import start_closed_loop
    from avc.engine.rotor import rotor_loop
    from controllers.fxlms import FxLMSConfig, SecondaryPathModel

    check_scenario(scn)
    model = checks.choice(model, "model", MODEL_KINDS)
    form = checks.choice(form, "form", FORMS)
    taps = fir_taps(form, taps)
    harmonics = checks.count(harmonics, "harmonics", 1)
    nyquist = scn.time.fs_hz / 2
    top_hz = harmonics * max(checks.number(mesh_hz, "mesh_hz", 0.0, nyquist, lo_open=True, hi_open=True,
                                           unit="Hz (below fs/2)"),
                             checks.optional(checks.number, mesh_hz_end, "mesh_hz_end", 0.0, nyquist, lo_open=True,
                                             hi_open=True, unit="Hz (below fs/2)") or 0.0)
    if top_hz >= scn.time.fs_hz / 2:
        raise InputError(f"harmonics: harmonic {harmonics} of the mesh frequency lies at {top_hz:g} Hz, at or "
                         f"above fs/2 = {nyquist:g} Hz", parameter="harmonics")
    mu = checks.optional(checks.number, mu, "mu", 0.0, lo_open=True)
    mu_fraction = checks.optional(checks.number, mu_fraction, "mu_fraction", 0.0, 1.0, lo_open=True, hi_open=True)
    for name, v in (("normalized", normalized), ("keep_result", keep_result), ("check_stability", check_stability),
                    ("track_model", track_model), ("loop_radius", loop_radius), ("time_series", time_series),
                    ("modified", modified)):
        checks.flag(v, name)
    model_phase_error_deg = checks.number(model_phase_error_deg, "model_phase_error_deg", -180.0, 180.0, unit="deg")
    snr_ref_db = checks.snr_db(snr_ref_db, "snr_ref_db")
    snr_err_db = checks.snr_db(snr_err_db, "snr_err_db")
    seed = checks.seed(seed)
    force_limit_n = checks.number(force_limit_n, "force_limit_n", 0.0, lo_open=True, allow_inf=True,
                                  unit="N (N m for torque concepts; inf: no limit)")
    voltage_limit_v = checks.optional(checks.number, voltage_limit_v, "voltage_limit_v", 0.0, lo_open=True, unit="V")
    if isinstance(leak, (bool, np.bool_)):
        raise InputTypeError(f"leak: expected a number >= 0 or one per actuator, got {leak!r}", parameter="leak")
    leak = checks.real_array(leak, "leak", (0, 1))
    from avc.engine.rotor import check_truncation
    from avc.studies.ranges import RUN_NUMBERS

    # the numbers a sweep case shares with this run get its ranges too
    for name, value in (("mesh_hz", mesh_hz), ("duration_s", duration_s), ("mu", mu),
                        ("model_phase_error_deg", model_phase_error_deg), ("snr_ref_db", snr_ref_db),
                        ("snr_err_db", snr_err_db), ("mu_fraction", mu_fraction),
                        *(("leak", float(b)) for b in np.atleast_1d(leak))):
        if isinstance(value, (float, np.floating)) or (isinstance(value, int) and not isinstance(value, bool)):
            try:
                RUN_NUMBERS[name](name, float(value))
            except InputError as exc:
                raise InputError(str(exc), parameter=name) from None
    if harmonics > 1:
        check_truncation(scn, top_hz, f"the highest controlled line (harmonic {harmonics})")
    if drift is not None:
        from avc.engine.drift import check_drift

        if mesh_hz_end is not None:
            raise InputError("drift: a drifting plant runs at a constant speed or with a mesh step, not a run-up",
                             parameter="drift")
        check_drift(drift, checks.number(duration_s, "duration_s", 0.0, lo_open=True, unit="s"))
    rl = rotor_loop(scn, concept, mesh_hz, duration_s, variant, mesh_hz_end, sensors, mesh_step=mesh_step)
    changes = ()
    if drift is not None:
        from avc.engine.drift import rotor_changes

        changes = rotor_changes(scn, rl, drift)
    concepts = rl.concepts
    J = len(concepts)
    rotor_run_work(rl, form, int(harmonics), int(taps), 2 if time_series else 1, allow_large,   # (+ the full record)
                   (("harmonics", int(harmonics)),) + ((("taps", int(taps)),) if form == "fir" else ())
                   + (("duration_s", duration_s),))
    name = "+".join(concepts)
    if voltage_limit_v is not None:
        if not any(c in STACK for c in concepts):
            raise InputError(f"voltage_limit_v applies to the stack concepts {', '.join(STACK)}, not {name}",
                             parameter="voltage_limit_v")
    leaks = np.atleast_1d(leak)
    if leaks.size not in (1, J):
        raise InputError(f"leak: one value or one per actuator ({J}: {name}), got {leaks.size}", parameter="leak")
    if not np.all(np.isfinite(leaks) & (leaks >= 0)):
        raise InputError(f"leak: every beta must be finite and >= 0, got {', '.join(f'{b:g}' for b in leaks)}",
                         parameter="leak")
    kind = "perturbed" if model == "exact" and model_phase_error_deg != 0.0 else model
    override = _measured_model(model_response, model, model_phase_error_deg, J, len(rl.sensors), int(harmonics))
    cfg_kw = {} if mu_fraction is None else {"mu_fraction": float(mu_fraction)}
    cfg = FxLMSConfig(form=form, harmonics=tuple(range(1, int(harmonics) + 1)), taps=taps, mu=mu,
                      normalized=normalized, leak=float(leaks[0]) if leaks.size == 1 else 0.0,
                      model=SecondaryPathModel(kind=kind, phase_error_deg=model_phase_error_deg, seed=seed + 1),
                      modified=bool(modified), **cfg_kw)
    vw = None
    if voltage_limit_v is not None:
        pair = (-float(voltage_limit_v), float(voltage_limit_v))
        vw = [pair if c in STACK else None for c in concepts] if J > 1 else pair
    dp, exc = rl.discrete, rl.exc
    run_kw = dict(displacement_outputs=rl.displacement_outputs, delay_samples=scn.time.delay_samples,
                  snr_ref_db=snr_ref_db, snr_err_db=snr_err_db, seed=seed, f_sat_n=force_limit_n, v_window_v=vw,
                  k_p_n_per_m=scn.piezo.stiffness_n_per_m, d33_m_per_v=scn.piezo.d33_m_per_v,
                  check_stability=check_stability, track_model=track_model,
                  leaks=None if leaks.size == 1 else leaks, kernel=kernel, model_override=override,
                  plant_changes=changes)
    pend = start_closed_loop(rl.plant, rl.drive, cfg, **run_kw)
    r = pend.result()
    mesh_hz = r.mesh_hz
    scales = [1.0 / scn.rotor.gear_base_radius_m if c in TORQUE else 1.0 for c in concepts]
    scale = scales[0]
    out = dict(concept=name, variant=rl.variant, mesh_hz=float(mesh_hz), fs_hz=dp.fs_hz,
               modes_kept=dp.n_modes, modes_dropped=dp.n_dropped,
               mesh_hz_start=r.mesh_hz_start,
               mesh_hz_end=None if exc.constant_speed or mesh_step is not None else float(mesh_hz_end),
               mesh_step=None if mesh_step is None else [float(mesh_step[0]), float(mesh_step[1])],
               drift=None if drift is None else dict(parameter=drift.parameter, fraction=float(drift.fraction),
                                                     t_start_s=float(drift.t_start_s), t_end_s=drift.t_end_s,
                                                     segments=int(drift.segments)),
               model_tracking=r.model_tracking, force_limit_n=force_limit_n, voltage_limit_v=voltage_limit_v,
               saturation=r.saturation, force_clamped_samples=r.force_clamped_samples,
               voltage_clamped_samples=r.voltage_clamped_samples,
               harmonics=list(cfg.harmonics), form=form, model=kind if override is None else "measured",
               delay_samples=r.delay_samples,
               mu=r.mu, mu_max=r.mu_max, normalized=normalized, leak=float(leaks[0]) if leaks.size == 1 else None,
               snr_ref_db=snr_ref_db, snr_err_db=snr_err_db, seed=seed,
               attenuation_db=r.attenuation_db, residual_db=r.residual_db, uncontrolled_db=r.uncontrolled_db,
               rms_uncontrolled_m_s2=r.rms_uncontrolled_m_s2, rms_residual_m_s2=r.rms_residual_m_s2,
               force_n=[f * scale for f in r.force_amp_n], force_phase_deg=np.rad2deg(r.force_phase_rad).tolist(),
               force_reported_as="torque / R_g" if concepts[0] in TORQUE else "force",
               force_peak_n=r.force_peak_n * scale, stroke_m=r.stroke_m,
               voltage_v=None, current_a=None, power_va=None, voltage_fd_v=None, td_vs_fd_db=None,
               converged_s=r.converged_s, converged_s_per_harmonic=r.converged_s_per_harmonic,
               not_converged_why=r.not_converged_why, convergence_rule=r.convergence_rule,
               saturated_at_end=r.saturated_at_end, residual_floor=r.residual_floor,
               residual_floor_db=r.residual_floor_db, residual_before_stop_db=r.residual_before_stop_db,
               diverged=r.diverged, diverged_at_s=r.diverged_at_s, verdict=r.verdict,
               saturated=r.saturated, within_limits=bool(not r.diverged and not r.saturated))
    f_lines = np.array(cfg.harmonics) * mesh_hz
    pzs = [None] * J
    if not r.diverged:
        hrr = rl.self_receptance(f_lines)
        for j, c in enumerate(concepts):
            if c in STACK:
                pzs[j] = _piezo(scn, r, j, hrr[:, j], voltage_limit_v)
    if J == 1 and pzs[0] is not None:
        pz = pzs[0]
        out.update(voltage_v=pz.voltage_amp_v, current_a=pz.current_amp_a, power_va=pz.power_va,
                   voltage_fd_v=pz.voltage_fd_amp_v, td_vs_fd_db=pz.td_vs_fd_db, voltage_swing_v=pz.v_swing_v,
                   within_limits=bool(out["within_limits"] and pz.within_limits), piezo_verdict=pz.verdict)
    if J > 1:
        acts = []
        for j, c in enumerate(concepts):
            a = r.actuators[j]
            pz = pzs[j]
            acts.append(dict(concept=c, force_n=[f * scales[j] for f in a["force_amp_n"]],
                             force_phase_deg=np.rad2deg(a["force_phase_rad"]).tolist(),
                             force_reported_as="torque / R_g" if c in TORQUE else "force",
                             force_peak_n=a["force_peak_n"] * scales[j], stroke_m=a["stroke_m"],
                             leak=float(r.leaks[j]),
                             voltage_v=None if pz is None else pz.voltage_amp_v,
                             current_a=None if pz is None else pz.current_amp_a,
                             power_va=None if pz is None else pz.power_va,
                             voltage_fd_v=None if pz is None else pz.voltage_fd_amp_v,
                             piezo_verdict=None if pz is None else pz.verdict))
            if pz is not None:
                out["within_limits"] = bool(out["within_limits"] and pz.within_limits)
        nh = len(cfg.harmonics)
        out.update(actuators=acts, leaks=list(r.leaks),
                   totals=dict(force_n=[sum(a["force_n"][h] for a in acts) for h in range(nh)] if not r.diverged
                               else None,
                               power_va=[sum(a["power_va"][h] for a in acts if a["power_va"] is not None)
                                         for h in range(nh)] if not r.diverged else None),
                   model_eigs=[[{"re": z.real, "im": z.imag} for z in e] for e in r.model_eigs],
                   radius_at_default=pend.bound.radius_at_default if loop_radius and pend.bound is not None
                   else None)
    if len(rl.sensors) > 1:
        out["sensors"] = [dict(sensor=s, **lv) for s, lv in zip(rl.sensors, r.sensors)]
    out = to_jsonable(out)
    if time_series:
        full = start_closed_loop(rl.plant, rl.drive, cfg, full_records=True, **run_kw)
        return FxLMSCase(out, r, _time_series(full, rl, concepts))
    return (out, r) if keep_result else out


def _time_series(full, rl, concepts) -> FxLMSTimeSeries:
    """:class:`FxLMSTimeSeries` of a run recorded at every sample (``full``: its PendingRun); a diverged
    run's records stop where it stopped."""
    rec = full.records
    n = int(rec.n_done)
    fs = float(rl.drive.fs_hz)
    d = np.asarray(full.reference().error[:n])
    m2 = full.sensor_noise[:n] if len(full.sensor_noise) else np.zeros_like(d)
    measured = np.asarray(rec.error[:n])
    units = tuple("rad/s^2" if s.endswith((".tx", ".ty")) else "m/s^2" for s in rl.sensors)   # accelerations
    return FxLMSTimeSeries(t_s=np.arange(n) / fs, te_m=np.asarray(rl.drive.d[:n]), disturbance=d,
                           error_uncontrolled=d + m2, error_controlled=measured - m2, error_measured=measured,
                           drive=np.asarray(rec.force[:n]), sensors=tuple(rl.sensors), error_units=units,
                           actuators=tuple(concepts),
                           drive_units=tuple("N m" if c in TORQUE else "N" for c in concepts), fs_hz=fs)


def _measured_model(response, model, phase_error_deg, J: int, K: int, n_lines: int):
    """The engine's model_override for a measured secondary path (``model_response``: an impulse
    response (M,), (M, K J) one column per path, (K, J, M), or complex per-line gains), or None."""
    if response is None:
        return None
    if model != "exact" or phase_error_deg != 0.0:
        raise InputError("model_response: a measured path is the model itself: give it with model='exact' and "
                         "no model_phase_error_deg", parameter="model_response")
    arr = np.asarray(response)
    if arr.ndim == 2 and not np.iscomplexobj(arr):
        if arr.shape[1] != K * J:
            raise InputError(f"model_response: {arr.shape[1]} columns; expected one per (sensor, actuator) path, "
                             f"K x J = {K * J}", parameter="model_response")
        arr = arr.T.reshape(K, J, -1)
    try:
        return model_override(arr, J, K, n_lines)
    except InputError as exc:
        raise InputError(f"model_response: {str(exc).split(': ', 1)[-1]}", parameter="model_response") from None


def line_power_ci_db(powers, level: float = 0.95):
    """The ``level`` confidence interval [dB] of the mean line power from the seeds' values, or None
    for fewer than two. The line power of Gaussian noise in one DFT bin is exponentially distributed,
    so 2 S mean / P is chi-square with 2 S degrees of freedom (the exact interval for S seeds); the
    mean of the powers is an unbiased estimate of P (its dB, 10 log10 of the mean, is what the rows
    report; the mean of the dB values would be biased low by about 2.5 dB for one seed)."""
    p = np.asarray(powers, dtype=float)
    if p.size < 2 or not np.all(np.isfinite(p)) or np.mean(p) <= 0:
        return None
    from scipy.stats import chi2

    dof = 2 * p.size
    lo, hi = chi2.ppf([(1 + level) / 2, (1 - level) / 2], dof)
    m = float(np.mean(p))
    return [10 * math.log10(dof * m / lo), 10 * math.log10(dof * m / hi)]


def seed_spread(powers):
    """The seeds' spread of the line power, std / mean (1 for the exponential distribution the
    interval assumes), or None for fewer than two seeds."""
    p = np.asarray(powers, dtype=float)
    return None if p.size < 2 or np.mean(p) <= 0 else float(np.std(p, ddof=1) / np.mean(p))


@single_threaded
def noise_sweep(scn, concept: str, mesh_hz: float = 300.0, snrs_db=(0, 10, 20, 30, 40), duration_s: float = 2.0,
                form: str = "narrowband", taps: int | None = None, seed: int = 0, variant=None, seeds: int = 8,
                progress=None, allow_large: bool = False) -> dict:
    """Reference-noise and sensor-noise sweeps at the controlled line (harmonic 1), like with like.
    ``progress(1, label=...)`` (optional) is called after each of the 2 x len(snrs_db) x seeds runs.

    Per SNR the simulated residual is the single-bin DFT power of the PHYSICAL housing acceleration
    over the steady tail (N_w samples, whole mesh periods), averaged over ``seeds`` realisations
    (seed, seed+1, ...): one realisation of a DFT bin of noise is exponentially distributed (a 95 %
    interval of -16 dB .. +4.8 dB about its mean), and the same seed at every SNR reuses the same
    normalised draws, so a single-seed sweep shows one constant offset at every SNR (seed 0 at
    300 Hz on c4: its sensor-noise bin happens to lie 14.9 dB below its expected value; the old
    "constant 16.8 dB" was that, not a formula error). Beside it, all in dB re 1 m/s^2 (power of
    the peak amplitude):

    * ``eq21_db``: Eq. 20-21 with per-bin densities (the feedforward Wiener limit at the DFT's
      resolution). Sensor noise: S_m2 in the bin, 4 sigma_m2^2/N_w. Reference noise: a tone sits in
      one bin and white m1 spreads over fs/2, so the bin SNR is SNR_r N_w/2 and the residual is
      uncontrolled - 10 log10(1 + SNR_r N_w/2) (not 1 + SNR_r: that is the broadband coherence).
    * ``realised_noise_db`` (sensor rows): the same bin of the m2 actually drawn (mean over the
      seeds): the physical residual follows it, realisation by realisation.
    * ``loop_db``: the converged adaptive loop's own prediction (:func:`avc.engine.noise.line_noise_power`,
      narrowband form only): the loop is a feedback notch with a bandwidth of its own. Sensor noise
      reaches the physical output as -T m2 (T = 1 at the line; exact). Reference noise passes the
      weights, u = w.(r + m1), reaches the error through S and is then suppressed by the loop's
      sensitivity at the line, which a feedforward Wiener filter does not have: so the simulation
      lies BELOW eq21_db by the loop's suppression (loop_db - eq21_db), and the m1 terms of the weight
      update (second order, the misadjustment) are neglected, so with a fast loop (large ``mu |S|^2``) the
      simulated residual can sit above loop_db.

    ``allow_large``: run even when the 2 x len(snrs_db) x seeds runs are estimated above
    :mod:`avc.worklimits`' limits (refused otherwise, with the estimate, before the first run).
    """
    from avc.engine.metrics import line_amplitudes, tail_window
    from avc.engine.noise import line_noise_power
    from avc.engine.paths import secondary_path
    from avc.engine.rotor import rotor_loop

    check_scenario(scn)
    seeds = checks.count(seeds, "seeds", 1)
    seed = checks.seed(seed)
    checks.callback(progress)
    if isinstance(snrs_db, (str, bytes)) or np.ndim(snrs_db) != 1:
        raise InputTypeError(f"snrs_db: expected a sequence of SNRs [dB], got {snrs_db!r}", parameter="snrs_db")
    snrs_db = tuple(checks.snr_db(v, "snrs_db") for v in snrs_db)
    if not snrs_db:
        raise InputError("snrs_db: give at least one SNR [dB]", parameter="snrs_db")
    parse_concepts(concept)
    checks.number(mesh_hz, "mesh_hz", 0.0, scn.time.fs_hz / 2, lo_open=True, hi_open=True, unit="Hz (below fs/2)")
    checks.number(duration_s, "duration_s", 0.0, lo_open=True, unit="s")
    checks.choice(form, "form", FORMS)
    taps = fir_taps(form, taps)
    checks.optional(checks.choice, variant, "variant", VARIANTS)
    n_runs = 2 * len(snrs_db) * int(seeds)
    rotor_run_work(rotor_loop(scn, concept, mesh_hz, duration_s, variant), form, 1, int(taps), n_runs, allow_large,
                   (("seeds", int(seeds)), ("duration_s", duration_s)))
    rows = []
    rl = None
    for which in ("reference", "sensor"):
        for snr in snrs_db:
            kw = dict(snr_ref_db=snr) if which == "reference" else dict(snr_err_db=snr)
            pw, pn, div = [], [], False
            for k in range(int(seeds)):
                js, r = fxlms_case(scn, concept, mesh_hz, 1, duration_s, form, taps if form == "fir" else None,
                                   seed=seed + k, variant=variant, keep_result=True, allow_large=True, **kw)
                if progress is not None:
                    progress(1, label=f"{which} {snr:g} dB")
                div = div or js["diverged"]
                nw = tail_window(len(r.tail_e), r.fs_hz, mesh_hz)
                if not js["diverged"]:
                    pw.append(abs(line_amplitudes(r.tail_e[-nw:, 0], r.tail_phase_rad[-nw:], [1])[0]) ** 2)
                    m2 = (r.tail_e_measured - r.tail_e)[-nw:, 0]
                    pn.append(abs(line_amplitudes(m2, r.tail_phase_rad[-nw:], [1])[0]) ** 2)
            unc = js["uncontrolled_db"][0]
            sim = 10 * math.log10(max(np.mean(pw), 1e-300)) if pw else None
            snr_lin = 10 ** (snr / 10)
            if which == "reference":
                eq21 = unc - 10 * math.log10(1 + snr_lin * nw / 2)
            else:
                sigma2 = js["rms_uncontrolled_m_s2"] ** 2 / snr_lin
                eq21 = 10 * math.log10(4 * sigma2 / nw)
            loop = None
            if form == "narrowband" and not div:
                if rl is None:
                    from avc.engine.arrays import loop_arrays

                    rl = rotor_loop(scn, concept, mesh_hz, duration_s, variant)
                    arr = loop_arrays(rl.plant, rl.displacement_outputs)
                om = np.array([2 * np.pi * mesh_hz / rl.plant.fs_hz])
                s_ = secondary_path(rl.plant, [mesh_hz], r.delay_samples)[:, 0, 0]
                if which == "sensor":
                    var = js["rms_uncontrolled_m_s2"] ** 2 / snr_lin
                    loop = 10 * math.log10(var * line_noise_power(arr, om, s_, r.mu, r.delay_samples, nw, "sensor"))
                else:
                    var = 0.5 / snr_lin * float(np.sum(np.asarray(r.weights) ** 2))
                    loop = 10 * math.log10(var * line_noise_power(arr, om, s_, r.mu, r.delay_samples, nw, "command"))
            ci = line_power_ci_db(pw)
            rows.append(dict(noise=which, snr_db=snr, seeds=int(seeds), tail_samples=nw, residual_db=sim,
                             residual_ci95_db=ci, loop_in_ci95=None if (ci is None or loop is None)
                             else bool(ci[0] <= loop <= ci[1]), seed_spread=seed_spread(pw),
                             eq21_db=eq21, loop_db=loop, uncontrolled_db=unc,
                             realised_noise_db=(10 * math.log10(max(np.mean(pn), 1e-300))
                                                if which == "sensor" and pn else None),
                             attenuation_db=None if sim is None else unc - sim,
                             difference_db=None if (sim is None or loop is None) else sim - loop,
                             below_eq21_db=None if sim is None else eq21 - sim, diverged=div))
    return to_jsonable(dict(concept=concept, mesh_hz=mesh_hz, form=form, seeds=int(seeds), rows=rows,
                            note="line residual = single-bin DFT power of the physical housing acceleration "
                                 "over the steady tail, mean over the seeds, with its 95 % confidence interval "
                                 "from the seeds (the mean power is chi-square with 2 x seeds degrees of "
                                 "freedom). eq21 = Eq. 21 with per-bin "
                                 "densities (sensor: 4 sigma^2/N_w; reference: unc - 10 log10(1 + SNR_r N_w/2)); "
                                 "loop = the converged feedback notch's prediction (exact for sensor noise; "
                                 "reference noise: fed through the weights and S, then suppressed by the loop's "
                                 "sensitivity, so below eq21; weight-update noise neglected). diff = "
                                 "simulated - loop."))


