"""The runner of the one closed-loop engine: validate, build the arrays, step, assemble a result.

:func:`run_closed_loop` runs the FxLMS loop (J actuators, K error sensors) of
:func:`avc.engine.kernel.loop_kernel` on any :class:`plant.loop.Plant` driven by a
:class:`avc.engine.drive.Drive` (the gear mesh TE, or user arrays). The sign and update conventions
are those of :mod:`controllers.steps`: e = d + S u, w <- (1 - mu beta_j) w - mu_eff sum_k e_k r_hat_kj.

What it does, in order: an open-loop pass (the uncontrolled error, same drive); the secondary paths
S_kj at the controlled lines (ZOH, with the computational delay D_c); the controller's models Shat
(exact, perturbed, FIR-matched, identified offline or online by NLMS on seeded probe noise); seeded
reference and sensor noise at the requested SNRs; the stability bound and the default step size; the
loop itself; metrics of the physical error (:mod:`avc.engine.metrics`).

Units: SI (s, the plant's input and output units: N or N m, m, m/s^2); Hz and dB only in the result.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from avc.engine import metrics
from avc.engine.arrays import loop_arrays, plant_switches, speed_steps
from avc.engine.bounds import stability_bound
from avc.engine.drive import check_finite
from avc.engine.filtered import filtered_reference
from avc.engine.guard import disturbance_l1
from avc.engine.modified import modified_bound, modified_models
from avc.engine.kernel import (FORM_FIR, FORM_NB, FORM_OFF, LoopModel, LoopRecords, LoopSettings, LoopSignals,
                               loop_kernel)
from avc.engine.paths import impulse_responses, secondary_path
from avc.errors import InputError, StabilityError, translate_errors
from avc.threads import blas_threads
from controllers.fxlms import FxLMSConfig, fir_matching, fir_response
from plant.excitation import noise_rms_for_snr

ID_KINDS = {"identified": 1, "online": 2}




def _per_actuator(name, v, J, default):
    """A scalar or one value per actuator, as a float array (J,)."""
    if v is None:
        return np.full(J, float(default))
    arr = np.atleast_1d(np.asarray(v, dtype=float))
    if arr.size == 1:
        arr = np.full(J, float(arr[0]))
    if arr.shape != (J,):
        raise InputError(f"{name}: give one value or one per actuator ({J}), got {np.shape(v)}", parameter=name)
    return arr


def _windows(v_window_v, J, k_p_n_per_m, d33_m_per_v):
    """Per actuator (kp, s_lo, s_hi) of the stack-voltage windows (kp = 0: none)."""
    kp, lo, hi = np.zeros(J), np.full(J, -math.inf), np.full(J, math.inf)
    if v_window_v is None:
        return kp, lo, hi, [None] * J
    wins = [v_window_v] if J == 1 or (len(v_window_v) == 2 and not hasattr(v_window_v[0], "__len__")) \
        else list(v_window_v)
    if len(wins) == 1 and J > 1:
        wins = wins * J
    if len(wins) != J:
        raise InputError(f"v_window_v: one (V_lo, V_hi) pair or None per actuator ({J}), got {len(wins)}",
                         parameter="v_window_v")
    kps = _per_actuator("k_p_n_per_m", 0.0 if k_p_n_per_m is None else k_p_n_per_m, J, 0.0)
    d33 = _per_actuator("d33_m_per_v", 0.0 if d33_m_per_v is None else d33_m_per_v, J, 0.0)
    out = []
    for j, w in enumerate(wins):
        if w is None:
            out.append(None)
            continue
        vw = tuple(float(x) for x in w)
        if len(vw) != 2 or any(math.isnan(x) for x in vw) or not vw[0] < vw[1]:
            raise InputError(f"v_window_v must be a pair (V_lo, V_hi) with V_lo < V_hi [V], got {w}",
                             parameter="v_window_v")
        for nm_, val in (("k_p_n_per_m", kps[j]), ("d33_m_per_v", d33[j])):
            if not (math.isfinite(val) and val > 0):
                raise InputError(f"{nm_} must be a positive finite number with v_window_v, got {val}", parameter=nm_)
        kp[j], lo[j], hi[j] = kps[j], d33[j] * vw[0], d33[j] * vw[1]
        out.append(vw)
    return kp, lo, hi, out


class PendingRun:
    """A finished kernel run (``records``: its :class:`~avc.engine.records.LoopRecords`; ``mu``, ``bound``) whose
    :class:`~avc.engine.result.ClosedLoopResult` is assembled at the first :meth:`result` call (with a
    lazy reference, only then is the open-loop reference pass run)."""

    __slots__ = ("records", "mu", "bound", "_finish", "_result", "reference", "sensor_noise")

    def __init__(self, records, mu, bound, finish, reference, sensor_noise):
        self.records, self.mu, self.bound, self._finish, self._result = records, mu, bound, finish, None
        self.reference = reference           # () -> the open-loop pass's LoopRecords (run at the first call)
        self.sensor_noise = sensor_noise     # (N, K) the seeded noise added at the error sensors ((0, K): none)

    def result(self):
        """The run's ClosedLoopResult (computed once)."""
        if self._result is None:
            with blas_threads():     # the metrics' small LAPACK (noise theory, fits) on the default threads
                self._result = self._finish()
            self._finish = None
        return self._result


def run_closed_loop(plant, drive, config: FxLMSConfig, **kw):
    """Run the FxLMS loop on ``plant`` driven by ``drive``; returns :class:`avc.engine.result.ClosedLoopResult`
    (the keywords of :func:`start_closed_loop`, the result assembled at once)."""
    return start_closed_loop(plant, drive, config, **kw).result()


def start_closed_loop(plant, drive, config: FxLMSConfig, *, displacement_outputs=None, delay_samples: int = 1,
                    snr_ref_db: float = math.inf, snr_err_db: float = math.inf, seed: int = 0,
                    f_sat_n=math.inf, v_window_v=None, k_p_n_per_m=None, d33_m_per_v=None, leaks=None,
                    track_model: bool = True, tail_s: float | None = None, max_history: int = 20000,
                    weight_history: int = 0, initial_weights=None, check_stability: bool = True,
                    bound_method: str = "exact", kernel=None, full_records: bool = False, model_override=None,
                    lazy_reference: bool = False, plant_changes=()) -> PendingRun:
    """Run the FxLMS loop on ``plant`` driven by ``drive``; returns a :class:`PendingRun` (its
    ``result()`` the :class:`avc.engine.result.ClosedLoopResult`).

    Parameters
    ----------
    plant : plant.loop.Plant
        Its roles give the disturbance inputs, the J actuator inputs and the K error outputs.
    drive : avc.engine.drive.Drive
        Disturbance samples and exact tones, reference phase (and FIR reference samples).
    config : controllers.fxlms.FxLMSConfig
        Form ("narrowband", "fir"), controlled harmonics (orders of the drive's phase), taps, mu
        (None: ``mu_fraction`` of the bound), normalisation, leakage beta, the model of Shat.
    displacement_outputs : sequence, optional
        One plant output per actuator: the displacement at its coordinate (stroke, voltage windows).
    delay_samples : int
        Computational delay D_c >= 1 [samples], part of the secondary path.
    snr_ref_db, snr_err_db : float
        Reference SNR (per channel) and error-sensor SNR re the uncontrolled error power; inf: none.
    seed : int
        Seeds every random signal (noise, probes, perturbations).
    f_sat_n : float or (J,)
        Force limit per actuator [N or N m]; inf: ideal.
    v_window_v : (V_lo, V_hi), or one pair (or None) per actuator
        Stack-voltage window [V] with ``k_p_n_per_m`` and ``d33_m_per_v``: the force is clamped so that
        V = (F + K_p x_r)/(K_p d33) stays inside, at both ends of each hold (x_r the total displacement).
    leaks : (J,), optional
        Leakage beta_j per actuator (default: ``config.leak`` for all): the converged split minimises
        sum_k |e_k|^2 + sum_j beta_j |w_j|^2 (an effort weight per actuator).
    track_model : bool
        Run-up: the narrowband model follows the instantaneous frequency (else: the final one).
    tail_s : float, optional
        Steady tail for the metrics (default the last 20 %, at least 0.05 s).
    max_history : int
        Length of the decimated histories (ignored with ``full_records``).
    weight_history : int
        Record the weights every this many samples (0: no weight history).
    initial_weights : array (J, nw), optional
        Start weights (nw = taps for FIR, 2 H for narrowband: cos block then sin block).
    check_stability : bool
        Refuse a mu beyond the bound (StabilityError naming mu_max).
    bound_method : {"exact", "phasor"}
    full_records : bool
        Keep every sample of error, command and displacement (the library's run.error / run.command).
    model_override : ("plant", Plant) or ("gains", (K, J, H) complex) or ("fir", (K, J, M)), optional
        The controller's model instead of ``config.model``: another plant's secondary path, per-line
        gains, or FIR paths (the narrowband form then filters its references through them).
    lazy_reference : bool
        Run the open-loop reference pass (the uncontrolled error, for the levels and the attenuation)
        only when the result is first asked for, not before the loop. It is run first anyway where the
        loop needs the uncontrolled power (sensor noise at an SNR, an identification probe) or the
        drive carries exact tones; otherwise the divergence limits follow the disturbance's running
        peak times the l1 bound of its path (:func:`disturbance_l1`; the kernel's causal guard) instead of
        the uncontrolled peak (a looser guard: a diverging run is stopped a little later).
    plant_changes : sequence of :class:`avc.engine.arrays.PlantChange`, optional
        Other plants that take over during the run (a drifting stiffness), the state mapped across each
        change; the controller's models, the bound and mu stay those of ``plant`` (it does not know). A
        drive whose speed steps (:func:`avc.engine.arrays.speed_steps`) runs the same way: each stretch at
        its constant speed, the tones exact.
    """
    def opts():
        return dict(displacement_outputs=displacement_outputs, delay_samples=delay_samples, snr_ref_db=snr_ref_db,
                    snr_err_db=snr_err_db, seed=seed, f_sat_n=f_sat_n, v_window_v=v_window_v,
                    k_p_n_per_m=k_p_n_per_m, d33_m_per_v=d33_m_per_v, leaks=leaks, track_model=track_model,
                    tail_s=tail_s, max_history=max_history, weight_history=weight_history,
                    initial_weights=initial_weights, check_stability=check_stability, bound_method=bound_method,
                    full_records=full_records, model_override=model_override, lazy_reference=lazy_reference,
                    plant_changes=tuple(plant_changes))
    key = None
    if (lazy_reference and snr_err_db == math.inf and snr_ref_db == math.inf and model_override is None
            and config.model.kind not in ID_KINDS and not drive.tones and drive.constant_hz is not None
            and not plant_changes):
        key = _prepared_key(drive, config, initial_weights, (
            displacement_outputs, delay_samples, seed, f_sat_n, v_window_v, k_p_n_per_m, d33_m_per_v, leaks,
            track_model, tail_s, max_history, weight_history, check_stability, bound_method, full_records))
    if key is None:
        prep = _prepare(plant, drive, config, kernel, **opts())
    else:       # the same run again on new samples: its set-up as kept on the plant
        prep = plant.memo(("prepared run",) + key, lambda: _prepare(plant, drive, config, kernel, **opts()))
    return _launch(plant, drive, config, prep, kernel)


class _Prepared(NamedTuple):
    """What a run needs besides the drive's samples (:func:`_prepare`): the loop's arrays, models and
    settings (the divergence limits still open), the bound and mu, and what the metrics take."""

    arrays: object            # avc.engine.records.LoopPlantArrays
    harm: np.ndarray
    n_on: int
    n_tail: int
    tail_n: int
    dec: int
    nb: int
    dc: int
    f_sat: np.ndarray
    vwins: list
    kp: np.ndarray
    s_lo: np.ndarray
    s_hi: np.ndarray
    m1: np.ndarray
    m2: np.ndarray
    v: np.ndarray
    m1_rms: float
    m2_rms: np.ndarray
    g_est: np.ndarray
    tracking: str
    betas: np.ndarray
    mu: float
    bound: object
    settings: LoopSettings
    open_loop_settings: LoopSettings
    model: LoopModel
    open_loop_model: LoopModel
    reference_records: LoopRecords | None   # the reference pass when it ran first (else None: lazy)
    d_peak: float | None      # its peak (None: lazy, from the samples in _launch)
    g_l1: np.ndarray | None   # l1 + |feedthrough|, (K, nd), when finite: the kernel's causal guard
    s_den: float
    f_stack: float | None
    noise_e: float
    rhat_model: tuple | None = None   # (gain, extra delay) of the filtered reference made before the loop, or None
    switches: object = None   # avc.engine.records.PlantSwitches: the plants that take over during the run, or None


def _hashable(v):
    """``v`` with arrays and lists as nested tuples (None where that is not possible)."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        out = tuple(_hashable(x) for x in v)
        return None if any(x is None and y is not None for x, y in zip(out, v)) else out
    try:
        hash(v)
    except TypeError:
        return None
    return v


def _prepared_key(drive, config, initial_weights, rest):
    """The description under which a run's set-up is kept on the plant (the caller keeps only runs whose
    set-up does not depend on the drive's samples: the lazy reference pass, no sensor, reference or probe
    noise, no exact tones, constant speed, the plant's own model), or None where ``rest`` (the other
    arguments) cannot be made hashable."""
    try:
        hash(rest)
    except TypeError:            # an array or a list among them (leaks, f_sat_n, a voltage window)
        hashed = tuple(_hashable(v) for v in rest)
        if any(h is None and v is not None for h, v in zip(hashed, rest)):
            return None
        rest = hashed
    iw_key = None if initial_weights is None else (np.shape(initial_weights),
                                                   np.asarray(initial_weights, dtype=float).tobytes())
    try:
        hash(config)
    except TypeError:
        return None
    return (config, drive.n_samples, float(drive.fs_hz), float(drive.constant_hz), drive.xref is None,
            drive.d.shape[1], iw_key, rest)


def _launch(plant, drive, config, prep, kernel) -> PendingRun:
    """The run of :func:`start_closed_loop` on ``drive``'s samples with its set-up ``prep``: the
    divergence limits (from the samples' running peak in the loop itself with a finite l1 bound: no pass
    over d before it, and a non-finite sample ends the run there; else from the uncontrolled peak), the
    loop, and the result to be assembled."""
    kernel = kernel or loop_kernel
    kept = [prep.reference_records]          # the open-loop pass, run at most once

    def reference_pass():
        if kept[0] is None:
            kept[0] = _reference_pass(kernel, prep.arrays, drive, prep.harm, prep.open_loop_model,
                                      prep.open_loop_settings, prep.switches)
        return kept[0]

    reference, d_peak = prep.reference_records, prep.d_peak
    u_floor = 1e6 * prep.f_stack if prep.f_stack is not None else 0.0
    if d_peak is None and prep.g_l1 is not None:
        settings = prep.settings._replace(e_lim=prep.noise_e, u_lim=u_floor + 1e-300, g_l1=prep.g_l1, e_scale=1e3,
                                          u_scale=1e6 / prep.s_den)
    else:
        if d_peak is None:                    # (an l1 bound that is not finite: the uncontrolled peak itself)
            check_finite(drive)
            reference = reference_pass()
            d_peak = _uncontrolled_peak(reference, prep.tail_n)
        settings = prep.settings._replace(e_lim=1e3 * d_peak + prep.noise_e,
                                          u_lim=max(1e6 * d_peak / prep.s_den, u_floor) + 1e-300)
    signals = _signals(drive, prep.harm, prep.m1, prep.m2, prep.v)
    if prep.rhat_model is not None:
        signals = signals._replace(rhat=exact_filtered_reference(prep.arrays, drive, prep.harm, prep.m1, prep.dc,
                                                                 *prep.rhat_model))
    records = (kernel(prep.arrays, signals, prep.model, settings) if prep.switches is None
               else kernel(prep.arrays, signals, prep.model, settings, prep.switches))
    if records.diverged and settings.g_l1.shape[0] and not np.all(np.isfinite(drive.d[records.n_done:][:1])):
        raise InputError("disturbance: every sample must be finite", parameter="disturbance")

    def finish():
        return metrics.assemble(
            plant=plant, arrays=prep.arrays, drive=drive, config=config, records=records,
            reference=reference_pass(), mu=prep.mu, bound=prep.bound,
            n_on=prep.n_on, n_tail=prep.n_tail, tail_n=prep.tail_n, dec=prep.dec, nb=prep.nb, delay=prep.dc,
            f_sat=prep.f_sat, windows=prep.vwins, kp=prep.kp, s_lo=prep.s_lo, s_hi=prep.s_hi, m1_rms=prep.m1_rms,
            m2_rms=prep.m2_rms, m2=prep.m2, g_est=prep.g_est, tracking=prep.tracking, betas=prep.betas)
    return PendingRun(records, prep.mu, prep.bound, finish, reference_pass, prep.m2)


def _signals(drive, harm, m1, m2, v) -> LoopSignals:
    """The loop's signals: the drive's samples, phase and FIR reference, the lines, the noises."""
    xref = np.zeros(0) if drive.xref is None else np.ascontiguousarray(drive.xref)
    return LoopSignals(d=drive.d, phase=np.ascontiguousarray(drive.phase_rad), harm=harm, xref=xref, m1=m1, m2=m2, v=v)


def reference_samples(drive, harm, m1) -> np.ndarray:
    """(N,) the FIR form's reference as the loop reads it: the drive's samples (or the sum of cosines of the
    controlled orders of its phase), plus the reference noise."""
    if drive.xref is not None:
        x = np.array(drive.xref, dtype=float)
    else:
        ph = np.asarray(drive.phase_rad)
        x = np.zeros(len(ph))
        for h in harm:
            x += np.cos(h * ph)
    if m1.shape[1]:
        x += m1[0]
    return x


def exact_filtered_reference(arrays, drive, harm, m1, delay, gain=1.0, extra_delay=0) -> np.ndarray:
    """(K, J, N) the exact model's filtered reference of the FIR form (:mod:`avc.engine.filtered`)."""
    return filtered_reference(arrays, reference_samples(drive, harm, m1), delay, gain, extra_delay)


def _reference_pass(kernel, arrays, drive, harm, model, settings, switches=None) -> LoopRecords:
    """The open-loop pass of ``drive`` (controller off, no noise, ``model`` and ``settings`` of the open loop;
    ``switches``: the plants that take over during the run, or None)."""
    K, J = arrays.ce.shape[0], arrays.bu.shape[0]
    sig = _signals(drive, harm, np.zeros((1, 0)), np.zeros((0, K)), np.zeros((0, J)))
    return kernel(arrays, sig, model, settings) if switches is None else kernel(arrays, sig, model, settings, switches)


def _uncontrolled_peak(reference: LoopRecords, tail_n) -> float:
    """max |e| of the reference pass (its decimated record and its full-rate physical tail)."""
    return max(float(np.max(np.abs(reference.error))) if len(reference.error) else 0.0,
               float(np.max(np.abs(reference.tail_physical_error))) if tail_n else 0.0, 1e-30)


def _prepare(plant, drive, config, kernel, *, displacement_outputs, delay_samples, snr_ref_db, snr_err_db, seed,
             f_sat_n, v_window_v, k_p_n_per_m, d33_m_per_v, leaks, track_model, tail_s, max_history,
             weight_history, initial_weights, check_stability, bound_method, full_records, model_override,
             lazy_reference, plant_changes=()) -> _Prepared:
    """Everything of :func:`start_closed_loop` before the loop runs, with the checks of its arguments."""
    translate_errors(config.validate)()
    if int(delay_samples) != delay_samples or delay_samples < 1:
        raise InputError(f"delay_samples must be an integer >= 1 (the computational delay), got {delay_samples}",
                         parameter="delay_samples")
    for nm, v in (("snr_ref_db", snr_ref_db), ("snr_err_db", snr_err_db)):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            raise InputError(f"{nm} must be a number or inf, got {v}", parameter=nm)
    if abs(drive.fs_hz - plant.fs_hz) > 1e-9 * plant.fs_hz:
        raise InputError(f"the drive's fs_hz {drive.fs_hz} differs from the plant's {plant.fs_hz}")
    if drive.d.shape[1] != len(plant.disturbance_inputs):
        raise InputError(f"the drive has {drive.d.shape[1]} disturbance channel(s), the plant "
                         f"{len(plant.disturbance_inputs)} disturbance input(s)")
    harm = np.asarray(config.harmonics, dtype=float)
    drive.check_lines(harm)
    J, K = len(plant.actuator_inputs), len(plant.error_outputs)
    f_sat = _per_actuator("f_sat_n", f_sat_n, J, math.inf)
    if not np.all(f_sat > 0):
        raise InputError(f"f_sat_n must be > 0 (inf = no saturation), got {f_sat_n}", parameter="f_sat_n")
    betas = _per_actuator("leaks", leaks, J, config.leak)
    if not np.all(np.isfinite(betas) & (betas >= 0)):
        raise InputError(f"leaks: every beta_j must be finite and >= 0, got {leaks}", parameter="leaks")
    kp_, s_lo, s_hi, vwins = _windows(v_window_v, J, k_p_n_per_m, d33_m_per_v)
    kernel = kernel or loop_kernel     # (the module's, looked up at each call)
    fs = plant.fs_hz
    N = drive.n_samples
    base = drive.base_hz
    f_end = float(base[-1])
    nh = len(harm)
    model = config.model
    dc = int(delay_samples)
    constant = drive.constant_speed
    steps = None if constant else speed_steps(base)      # a stepped speed: constant in each stretch
    arrays = loop_arrays(plant, displacement_outputs, drive.tones, float(base[0]) if constant or steps else base)
    switches = None
    if steps is not None or plant_changes:
        if arrays.tone_grid.shape[1]:
            raise InputError("a plant that changes during a run needs a constant speed or speed steps, not a "
                             "run-up", parameter="drift")
        switches = plant_switches(plant, displacement_outputs, drive.tones, base, plant_changes)
    if not np.all(1.0 + kp_ * np.diag(arrays.dxu) > 0):
        raise InputError("the stack stiffness and the plant's displacement feedthrough give 1 + K_p x_f <= 0")
    tail_n = min(max(int(round((tail_s if tail_s is not None else max(0.2 * (N - 1) / fs, 0.05)) * fs)), 1), N)
    n_tail = N - tail_n
    nb = max(int(round(fs * 0.005)), 1)
    dec = 1 if full_records else max(int(math.ceil(N / max_history)), 1)
    empty_j = np.zeros((0, J))
    step = drive.phase_step() if arrays.tone.shape[0] and not arrays.tone_grid.shape[1] else 0.0  # (tones' rotation)

    def loop_settings(**kw):
        base_kw = dict(form=FORM_OFF, taps=1, normalized=False, shat_fir=False, id_mode=0, n_on=N, n_tail=n_tail,
                       dec=dec, lc_block=nb, w_dec=0, delay=dc, mu=0.0, leak=np.ones(J), eps=1.0, mu_id=0.0,
                       mu_online=0.0, f_sat=np.full(J, math.inf), e_lim=math.inf, u_lim=math.inf, v_lim=False,
                       kp=np.zeros(J), s_lo=np.full(J, -math.inf), s_hi=np.full(J, math.inf), phase_step=step)
        base_kw.update(kw)
        return LoopSettings(**base_kw)

    # ---- open-loop pass: the uncontrolled error (now, or when the result is asked for)
    open_loop_model = LoopModel(g_re=np.zeros((K, J, nh, 1)), g_im=np.zeros((K, J, nh, 1)),
                                shat=np.zeros((K, J, 1)), w0=np.zeros((J, 1)))

    d_peak, l1 = math.inf, None
    if lazy_reference and not (snr_err_db < math.inf or model.kind in ID_KINDS or arrays.tone.shape[0]
                               or arrays.tone_grid.shape[0]):
        reference = None
        d_power = np.zeros(K)      # (the sensor noise is off and nothing is identified: d_power is not used)
        l1 = plant.memo(("disturbance_l1", None if displacement_outputs is None else tuple(displacement_outputs)),
                        lambda: disturbance_l1(arrays))       # (no tones here: bd is the plant's)
        d_peak = None              # from the drive's samples and l1, in _launch
    if d_peak is not None:
        check_finite(drive)
        reference = _reference_pass(kernel, arrays, drive, harm, open_loop_model, loop_settings(), switches)
        tail_d = reference.tail_physical_error                     # (tail_n, K)
        d_power = np.mean(tail_d ** 2, axis=0) if tail_n else np.zeros(K)
        d_peak = _uncontrolled_peak(reference, tail_n)

    # ---- the secondary paths and the controller's models
    def rng(i):   # the seeded streams (0: reference noise, 1: sensor noise, 2: probe), made when drawn
        return np.random.default_rng(np.random.SeedSequence([int(seed), 7]).spawn(3)[i])
    f_lines = harm * f_end
    om = 2 * np.pi * f_lines / fs
    s_true = np.moveaxis(secondary_path(plant, f_lines, dc), 0, -1)       # (K, J, H)
    M = int(model.fir_taps)
    # the FIR form's exact (or gain- and delay-perturbed) model filters the reference before the loop
    exact_rhat = (config.form == "fir" and model_override is None and (
        model.kind == "exact" or (model.kind == "perturbed" and model.phase_error_deg == 0.0)))
    need_ir = (config.form == "fir" and not exact_rhat) or model.kind in ID_KINDS
    ir = impulse_responses(plant, max(M, 4096), dc) if need_ir else None  # (K, J, n), FIR/probe only
    pert = model.perturbation * np.exp(-1j * om * model.extra_delay)      # (H,)
    g = s_true * pert
    n_on, id_mode, shat_fir = 0, 0, False
    v = empty_j
    shat0 = np.zeros((K, J, M))
    ir_model = ir
    fir_given = False
    if model_override is not None:
        kind_o, val = model_override
        if kind_o == "plant":
            if (len(val.actuator_inputs), len(val.error_outputs)) != (J, K) or abs(val.fs_hz - fs) > 1e-9 * fs:
                raise InputError("model: the model plant must have the plant's actuators, error outputs and fs_hz",
                                 parameter="model")
            g = np.moveaxis(secondary_path(val, f_lines, dc), 0, -1)
            ir_model = impulse_responses(val, max(M, 4096), dc) if need_ir else None
        elif kind_o == "gains":
            g = np.asarray(val, dtype=complex).reshape(K, J, nh)
        else:
            shat0 = np.ascontiguousarray(np.asarray(val, dtype=float))
            M = shat0.shape[2]
            shat_fir = fir_given = True
    if fir_given:              # the model came as FIR paths: nothing to identify or to match
        pass
    elif model.kind in ID_KINDS:
        id_mode, shat_fir = ID_KINDS[model.kind], True
        n_on = int(round(model.id_duration_s * fs))
        if n_on >= N - tail_n:
            raise InputError(f"model id_duration_s={model.id_duration_s} leaves no time for control before the tail")
        probe = model.probe_rms
        if probe is None:   # probe response at the sensors probe_snr_db above the disturbance
            probe = math.sqrt(float(np.max(d_power)) * 10 ** (model.probe_snr_db / 10)) / max(
                float(np.max(np.linalg.norm(ir, axis=2))), 1e-300)
        v = probe * rng(2).standard_normal((N, J))
        if model.kind == "identified":
            v[n_on:] = 0.0
        else:
            v[n_on:] *= 0.1   # auxiliary noise during control: -20 dB of the probe
    elif exact_rhat:           # the secondary path's own recursion on the reference (avc.engine.filtered)
        shat_fir = True
        M = 1
        shat0 = np.zeros((K, J, 1))
    elif config.form == "fir":
        shat_fir = True

        def match():       # the FIR model matched to the gains at the lines (the same for every run)
            out = np.zeros((K, J, M))
            for k in range(K):
                for j in range(J):
                    ir_m = np.concatenate([np.zeros(model.extra_delay), ir_model[k, j]])[:M] * (1 + model.gain_error)
                    out[k, j] = fir_matching(ir_m, M, om, g[k, j])
            return out
        if model_override is None:
            shat0 = plant.memo(("fir_model", M, om.tobytes(), dc, int(model.extra_delay), float(model.gain_error),
                                np.ascontiguousarray(g).tobytes()), match).copy()
        else:
            shat0 = match()
    if exact_rhat:
        g_est = g
    elif (config.form == "fir" and model.kind not in ID_KINDS) or fir_given:
        g_est = np.stack([np.stack([fir_response(shat0[k, j], om) for j in range(J)]) for k in range(K)])
    else:
        g_est = g   # identified models are judged by the exact model's bound (they approximate it)
    if config.modified and not fir_given:   # one FIR model for both sides of the modified error
        mp = model_override[1] if model_override is not None and model_override[0] == "plant" else None
        exact = mp is None and model_override is None and model.perturbation == 1.0 and model.extra_delay == 0
        ratios = None if exact or mp is not None else g / s_true        # Shat / S at the lines
        shat0 = (mp or plant).memo(("modified model", dc, om.tobytes(), None if ratios is None else ratios.tobytes()),
                                   lambda: modified_models(mp or plant, dc, ratios, om)).copy()
        M, shat_fir = shat0.shape[2], True
    if config.modified:
        g_est = np.stack([np.stack([fir_response(shat0[k, j], om) for j in range(J)]) for k in range(K)])
    g_run = g_est[..., None]                                               # (K, J, H, 1)
    runup = not constant
    bound_f = [f_end]
    tracking = "constant speed"
    if runup:
        bound_f = list(np.linspace(float(base.min()), float(base.max()), 5)) if steps is None else \
            sorted({float(base[0]), *map(float, steps[1])})
        tracking = "final"
        if track_model and config.form == "narrowband" and model.kind in ("exact", "perturbed"):
            # a ramp: the gains on a fine grid, interpolated; speed steps: each speed's own gains, exact
            grid = np.linspace(float(base.min()), float(base.max()), 2001) if steps is None else np.unique(base)
            g_run = np.empty((K, J, nh, N), complex)
            for hi_, hk in enumerate(harm):
                sg = np.moveaxis(secondary_path(plant, hk * grid, dc), 0, -1)   # (K, J, n_grid)
                sg = sg * model.perturbation * np.exp(-2j * np.pi * hk * grid / fs * model.extra_delay)
                for k in range(K):
                    for j in range(J):
                        if steps is not None:
                            g_run[k, j, hi_] = sg[k, j][np.searchsorted(grid, base)]
                            continue
                        g_run[k, j, hi_] = (np.interp(base, grid, sg[k, j].real)
                                            + 1j * np.interp(base, grid, sg[k, j].imag))
            tracking = "instantaneous"

    # ---- noise
    ref_ch = 1 if config.form == "fir" else 2 * nh
    ref_power = nh / 2.0 if config.form == "fir" else 0.5
    if drive.xref is not None:
        ref_power = float(np.mean(np.ascontiguousarray(drive.xref) ** 2))
    m1_rms = noise_rms_for_snr(ref_power, snr_ref_db)
    m1 = m1_rms * rng(0).standard_normal((ref_ch, N)) if m1_rms > 0 else np.zeros((1, 0))
    m2_rms = np.array([noise_rms_for_snr(float(p), snr_err_db) for p in d_power])
    m2 = (rng(1).standard_normal((N, K)) * m2_rms[None, :]) if np.any(m2_rms > 0) else np.zeros((0, K))

    # ---- step size (a run-up: the smallest bound over 5 frequencies of the ramp)
    bound = None
    try:
        if config.modified:      # its own bound, from the model's gains (avc.engine.modified)
            bound = modified_bound(config, shat0, [2 * np.pi * harm * fb / fs for fb in bound_f], s_true, dc)
            bound_f = []
        for fb in bound_f:
            gb = g_est
            if g_run.shape[3] > 1:
                k_n = int(np.argmin(np.abs(base - fb)))
                gb = g_run[..., k_n]
            b = stability_bound(plant, arrays, config, fb, dc, shat_gains=gb, method=bound_method,
                                ref_noise_power=(m1_rms ** 2 if config.form == "fir" else 0.0))
            if bound is None or b.mu_max < bound.mu_max:
                bound = b
    except StabilityError:
        bound = None
        if check_stability:
            raise
    mu = config.mu
    if mu is None:
        if bound is None:
            raise StabilityError("no stable default mu: the model phase error is >= 90 deg")
        mu = bound.mu_default
    elif check_stability and bound is not None and mu > bound.mu_max:
        raise StabilityError(f"mu={mu:.4g} exceeds the stability bound mu_max={bound.mu_max:.4g} ({bound.rule})")

    if np.any(float(mu) * betas >= 1.0):    # the update's factor 1 - mu beta would be <= 0: w flips sign each sample
        raise InputError(f"leak: mu x beta = {float(np.max(float(mu) * betas)):.3g} >= 1 makes the weight factor "
                         f"1 - mu beta <= 0; the leakage beta (leak) must stay below 1/mu = {1.0 / float(mu):.3g}",
                         parameter="leak")
    form = FORM_FIR if config.form == "fir" else FORM_NB
    L = int(config.taps) if form == FORM_FIR else 1
    nw = L if form == FORM_FIR else 2 * nh
    w0 = np.zeros((J, nw))
    if initial_weights is not None:
        w0 = np.asarray(initial_weights, dtype=float)
        if w0.ndim == 1 and J == 1:
            w0 = w0[None, :]
        if w0.shape != (J, nw) or not np.all(np.isfinite(w0)):
            raise InputError(f"initial_weights: expected finite ({J}, {nw}) (actuators x "
                             f"{'taps' if form == FORM_FIR else '2 x harmonics'}), got {np.shape(initial_weights)}",
                             parameter="initial_weights")
        w0 = np.ascontiguousarray(w0)
    # divergence: error 1e3 x the uncontrolled peak; command 1e6 x the force that would cancel it (the
    # limits set in _launch, from these and the peak)
    s_den = max(float(np.min(np.abs(s_true))), 1e-300)
    f_stack = None
    if np.any(kp_ > 0):   # a clamped stack can demand |F| up to K_p (|x_r| + d33 |V|)
        f_stack = float(np.max(kp_ * (1e3 * np.maximum(np.abs(np.where(kp_ > 0, s_lo, 0.0)),
                                                       np.abs(np.where(kp_ > 0, s_hi, 0.0)))) + 1e-3))
    run_settings = loop_settings(
        form=form, taps=L, normalized=bool(config.normalized), shat_fir=shat_fir, id_mode=id_mode, n_on=n_on,
        w_dec=int(weight_history), mu=float(mu), leak=1.0 - float(mu) * betas, eps=float(config.eps),
        mu_id=float(model.id_mu), mu_online=float(model.online_mu if model.kind == "online" else model.id_mu),
        f_sat=f_sat, e_lim=math.inf, u_lim=math.inf, v_lim=bool(np.any(kp_ > 0)), kp=kp_, s_lo=s_lo, s_hi=s_hi,
        modified=bool(config.modified))
    # (copies: a view of a read-only path, even one of size 1 that counts as contiguous, would make numba
    # compile the loop again for read-only arrays)
    loop_model = LoopModel(g_re=np.array(g_run.real, order="C"), g_im=np.array(g_run.imag, order="C"),
                           shat=np.array(shat0, dtype=float, order="C"), w0=w0)
    return _Prepared(arrays=arrays, harm=harm, n_on=n_on, n_tail=n_tail, tail_n=tail_n, dec=dec, nb=nb, dc=dc,
                     f_sat=f_sat, vwins=vwins, kp=kp_, s_lo=s_lo, s_hi=s_hi, m1=m1, m2=m2, v=v, m1_rms=m1_rms,
                     m2_rms=m2_rms, g_est=g_est, tracking=tracking, betas=betas, mu=float(mu), bound=bound,
                     settings=run_settings, open_loop_settings=loop_settings(), model=loop_model,
                     open_loop_model=open_loop_model, reference_records=reference, d_peak=d_peak,
                     g_l1=None if l1 is None or not np.all(np.isfinite(l1)) else np.ascontiguousarray(l1 + abs(arrays.ded)),
                     s_den=s_den, f_stack=f_stack, noise_e=10 * (float(np.max(m2_rms)) * 6),
                     rhat_model=((1.0 + float(model.gain_error), int(model.extra_delay)) if exact_rhat else None),
                     switches=switches)
