"""Broadband FIR FxLMS on any loop plant: any reference signal, no lines, the limits beside the result.

The loop is the one fused kernel (:func:`avc.engine.kernel.loop_kernel`, FIR form) with the conventions
of :mod:`avc.engine.loop`: e = d + S u, S = z^{-D_c} H, w_j <- (1 - mu beta_j) w_j - mu_eff sum_k e_k r_hat_kj.
What this module adds is what a reference without lines needs:

* the model's filtered reference r_hat: with the exact model (or another plant as the model) the
  path's own recursion on the reference before the loop (:mod:`avc.engine.filtered`), with an FIR model
  (given, or ``("truncated", M)``: the plant's impulse response cut at M taps) the kernel's FIR filter;
* the step bound of :func:`avc.engine.bounds.broadband_fir_bound` from that filtered reference;
* the result with the limits of :mod:`avc.engine.limits` over the run's steady tail.

Units: the plant's (SI); Hz and dB in the result.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from avc.engine import limits
from avc.engine.arrays import loop_arrays
from avc.engine.bounds import broadband_fir_bound
from avc.engine.filtered import filtered_reference
from avc.engine.guard import disturbance_l1
from avc.engine.kernel import FORM_FIR, FORM_OFF, LoopModel, LoopSettings, LoopSignals, loop_kernel
from avc.engine.paths import impulse_responses
from avc.errors import InputError, StabilityError
from controllers.fxlms import FxLMSConfig
from avc.threads import blas_threads
from plant.excitation import noise_rms_for_snr

TAIL_FRACTION = 0.2          # the steady tail of the metrics: the last fifth of the run
MIN_TAIL = 256               # ... at least this many samples (one Welch segment)


@dataclass(frozen=True, eq=False)
class BroadbandResult:
    """The figures of a broadband FIR run (:func:`start_broadband`), over the steady tail (the last
    ``TAIL_FRACTION`` of the run) unless said otherwise.

    ``attenuation_db`` holds one figure: the attenuation over the whole band 0..fs/2, from Welch spectra
    of the uncontrolled and the controlled (physical) error summed over the sensors;
    ``band_attenuation_db`` the same in ``band_hz`` (None without a band). ``wiener_attenuation_db``
    (``band_wiener_attenuation_db``): what the best fixed ``taps``-tap causal filter leaves on the same
    tail, least squares of the filtered reference (true path) against the uncontrolled error;
    ``wiener_lookahead_attenuation_db`` the same L causal taps and ``taps // 2`` more on future reference
    samples (a look-ahead of L/2; it contains the causal filter, so the gap, the cost of causality, is
    >= 0). ``coherence_limit_db`` (``band_coherence_limit_db``): the reference's
    coherence limit on the uncontrolled error over the whole run. ``mu_max`` and ``bound_rule``: the
    step bound and how it was computed. ``rms_uncontrolled``, ``rms_residual``: RMS of the physical error over
    the tail and every sensor, in the plant's error unit (None: diverged)."""

    form: str
    fs_hz: float
    taps: int
    model: str
    mu: float
    mu_max: float | None
    bound_rule: str
    diverged: bool
    diverged_at_s: float | None
    verdict: str
    band_hz: tuple | None
    attenuation_db: list
    band_attenuation_db: float | None
    wiener_attenuation_db: float
    band_wiener_attenuation_db: float | None
    wiener_lookahead_attenuation_db: float
    coherence_limit_db: float
    band_coherence_limit_db: float | None
    rms_uncontrolled: float
    rms_residual: float | None
    n_actuators: int
    n_sensors: int
    tail_t_s: np.ndarray = field(repr=False)
    tail_e: np.ndarray = field(repr=False)
    tail_e_uncontrolled: np.ndarray = field(repr=False)
    lc_t_s: np.ndarray = field(repr=False)
    lc_db: np.ndarray = field(repr=False)
    lc_db_uncontrolled: np.ndarray = field(repr=False)   # (the learning curves: blocks of 5 ms, all sensors)
    harmonics: tuple = ()
    converged_s: float | None = None
    sensors: list = field(default_factory=list)
    actuators: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """The scalar figures (no arrays)."""
        keys = ("form", "fs_hz", "taps", "model", "mu", "mu_max", "bound_rule", "diverged", "diverged_at_s",
                "verdict", "band_hz", "attenuation_db", "band_attenuation_db", "wiener_attenuation_db",
                "band_wiener_attenuation_db", "wiener_lookahead_attenuation_db", "coherence_limit_db",
                "band_coherence_limit_db", "rms_uncontrolled", "rms_residual", "n_actuators", "n_sensors")
        return {k: getattr(self, k) for k in keys}


class BroadbandPending:
    """A finished broadband run (``records``, ``mu``, ``bound``) whose :class:`BroadbandResult` is
    assembled at the first :meth:`result` call (the open-loop pass, the spectra and the Wiener solve run
    then, once)."""

    __slots__ = ("records", "mu", "bound", "_finish", "_result", "_reference")

    def __init__(self, records, mu, bound, finish, reference):
        self.records, self.mu, self.bound, self._finish, self._result = records, mu, bound, finish, None
        self._reference = reference

    def reference(self):
        """The open-loop pass's records (the uncontrolled error)."""
        return self._reference()

    def result(self) -> BroadbandResult:
        if self._result is None:
            with blas_threads():     # the Wiener solve and the spectra: never dependent on the thread count
                self._result = self._finish()
            self._finish = None
        return self._result


def open_loop_error(plant, d) -> np.ndarray:
    """(N, K) the error outputs of ``plant`` without control, driven by the held samples ``d`` (N, nd):
    the loop's own plant step (:func:`avc.engine.kernel.loop_kernel`, controller off)."""
    J, K = len(plant.actuator_inputs), len(plant.error_outputs)
    d = np.ascontiguousarray(d, dtype=float)
    N = d.shape[0]
    st = LoopSettings(form=FORM_OFF, taps=1, normalized=False, shat_fir=False, id_mode=0, n_on=0, n_tail=N, dec=1,
                      lc_block=N + 1, w_dec=0, delay=1, mu=0.0, leak=np.ones(J), eps=1.0, mu_id=0.0, mu_online=0.0,
                      f_sat=np.full(J, math.inf), e_lim=math.inf, u_lim=math.inf, v_lim=False, kp=np.zeros(J),
                      s_lo=np.full(J, -math.inf), s_hi=np.full(J, math.inf))
    sig = LoopSignals(d=d, phase=np.zeros(N), harm=np.zeros(0), xref=np.zeros(0), m1=np.zeros((1, 0)),
                      m2=np.zeros((0, K)), v=np.zeros((0, J)))
    model = LoopModel(g_re=np.zeros((K, J, 0, 1)), g_im=np.zeros((K, J, 0, 1)), shat=np.zeros((K, J, 1)),
                      w0=np.zeros((J, 1)))
    return np.asarray(loop_kernel(loop_arrays(plant), sig, model, st).error)[:N]


def _model_filtered(arrays, plant, x, dc, model, J, K):
    """(rhat, shat, name): the filtered reference made before the loop (or None: the kernel filters x by
    the FIR ``shat`` (K, J, M)) and the model's name."""
    kind, val = model
    if kind == "exact":
        return filtered_reference(arrays, x, dc), np.zeros((K, J, 1)), "exact"
    if kind == "plant":
        if ((len(val.actuator_inputs), len(val.error_outputs)) != (J, K)
                or abs(val.fs_hz - plant.fs_hz) > 1e-9 * plant.fs_hz):
            raise InputError("model: the model plant must have the plant's actuators, error outputs and fs_hz",
                             parameter="model")
        return filtered_reference(loop_arrays(val), x, dc), np.zeros((K, J, 1)), "plant"
    if kind == "truncated":
        return None, np.array(impulse_responses(plant, int(val), dc), order="C"), f"fir ({int(val)} taps)"
    shat = np.ascontiguousarray(np.asarray(val, dtype=float))
    return None, shat, f"fir ({shat.shape[2]} taps, given)"


def start_broadband(plant, x, d, *, taps: int, model=("exact", None), mu=None, mu_fraction: float = 0.3,
                    normalized: bool = False, eps: float = FxLMSConfig.eps, leaks=None, delay_samples: int = 1,
                    snr_err_db: float = math.inf, seed: int = 0, weight_every: int = 0, initial_weights=None,
                    check_stability: bool = True, band_hz=None) -> BroadbandPending:
    """Run broadband FIR FxLMS on ``plant``: reference ``x`` (N,), disturbance samples ``d`` (N, nd).

    ``model``: ("exact", None), ("plant", Plant), ("truncated", M) or ("fir", (K, J, M) array);
    ``mu``: None for ``mu_fraction`` of the bound (normalised: mu_bar); ``leaks`` (J,) beta_j or None;
    ``snr_err_db``: sensor noise re the uncontrolled error power; ``band_hz``: (lo, hi) [Hz] of the
    band figures. Returns a :class:`BroadbandPending`."""
    fs = float(plant.fs_hz)
    J, K = len(plant.actuator_inputs), len(plant.error_outputs)
    arrays = loop_arrays(plant)
    x = np.ascontiguousarray(x, dtype=float)
    d = np.ascontiguousarray(d, dtype=float)
    N = len(x)
    L, dc = int(taps), int(delay_samples)
    rhat, shat, model_name = _model_filtered(arrays, plant, x, dc, model, J, K)
    r_model = rhat
    if r_model is None:    # the model's filtered reference for the bound: the FIR model on x
        r_model = np.stack([np.stack([signal.lfilter(shat[k, j], [1.0], x) for j in range(J)]) for k in range(K)])
    ir = impulse_responses(plant, max(4 * L, 8192), dc)
    bound = broadband_fir_bound(r_model, L, ir, normalized=normalized, eps=eps, mu_fraction=mu_fraction)
    if mu is None:
        mu = bound.mu_default
    elif check_stability and mu > bound.mu_max:
        raise StabilityError(f"mu={mu:.4g} exceeds the stability bound mu_max={bound.mu_max:.4g} ({bound.rule})")
    betas = np.zeros(J) if leaks is None else np.broadcast_to(np.asarray(leaks, dtype=float), (J,)).copy()
    if np.any(float(mu) * betas >= 1.0):
        raise InputError(f"leak: mu x beta = {float(np.max(mu * betas)):.3g} >= 1 makes the weight factor "
                         f"1 - mu beta <= 0; the leakage beta (leak) must stay below 1/mu = {1.0 / mu:.3g}",
                         parameter="leak")
    w0 = np.zeros((J, L)) if initial_weights is None else np.array(initial_weights, dtype=float, order="C")
    if w0.ndim == 1 and J == 1:
        w0 = w0[None, :]
    if w0.shape != (J, L) or not np.all(np.isfinite(w0)):
        raise InputError(f"initial_weights: expected finite ({J}, {L}) (actuators x taps), got "
                         f"{np.shape(initial_weights)}", parameter="initial_weights")
    tail_n = min(max(int(round(TAIL_FRACTION * N)), MIN_TAIL), N)
    n_tail = N - tail_n
    nb = max(int(round(fs * 0.005)), 1)

    def settings(**kw):
        base = dict(form=FORM_OFF, taps=1, normalized=False, shat_fir=False, id_mode=0, n_on=0, n_tail=n_tail,
                    dec=1, lc_block=nb, w_dec=0, delay=dc, mu=0.0, leak=np.ones(J), eps=float(eps), mu_id=0.0,
                    mu_online=0.0, f_sat=np.full(J, math.inf), e_lim=math.inf, u_lim=math.inf, v_lim=False,
                    kp=np.zeros(J), s_lo=np.full(J, -math.inf), s_hi=np.full(J, math.inf))
        base.update(kw)
        return LoopSettings(**base)

    empty = dict(phase=np.zeros(N), harm=np.zeros(0), m1=np.zeros((1, 0)), v=np.zeros((0, J)))
    open_model = LoopModel(g_re=np.zeros((K, J, 0, 1)), g_im=np.zeros((K, J, 0, 1)), shat=np.zeros((K, J, 1)),
                           w0=np.zeros((J, 1)))
    kept = []

    def reference_pass():
        if not kept:
            kept.append(loop_kernel(arrays, LoopSignals(d=d, xref=x, m2=np.zeros((0, K)), **empty), open_model,
                                    settings()))
        return kept[0]

    m2 = np.zeros((0, K))
    if snr_err_db < math.inf:
        p = np.mean(np.asarray(reference_pass().error)[:N] ** 2, axis=0)   # the uncontrolled error's power
        m2_rms = np.array([noise_rms_for_snr(float(pk), snr_err_db) for pk in p])
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]).spawn(3)[1])
        m2 = rng.standard_normal((N, K)) * m2_rms[None, :]
    # divergence: |e| above 1e3 x the l1 bound of the uncontrolled error from the disturbance's running
    # peak (the kernel's causal guard); a stable plant driven by a bounded command cannot get there unless
    # the weights grow without bound, so no separate command limit is needed
    l1 = disturbance_l1(arrays)
    noise_e = 60.0 * float(np.max(np.std(m2, axis=0))) if len(m2) else 0.0
    if np.all(np.isfinite(l1)):
        guard = dict(e_lim=noise_e, g_l1=np.ascontiguousarray(l1 + np.abs(arrays.ded)), e_scale=1e3, u_scale=0.0)
    else:
        peak = max(float(np.max(np.abs(reference_pass().error))), 1e-30)
        guard = dict(e_lim=1e3 * peak + noise_e)
    run_settings = settings(form=FORM_FIR, taps=L, normalized=bool(normalized), shat_fir=True, w_dec=int(weight_every),
                            mu=float(mu), leak=1.0 - float(mu) * betas, **guard)
    sig = LoopSignals(d=d, xref=x, m2=m2, rhat=np.zeros((0, 0, 0)) if rhat is None else rhat, **empty)
    model_arrays = LoopModel(g_re=np.zeros((K, J, 0, 1)), g_im=np.zeros((K, J, 0, 1)), shat=shat, w0=w0)
    records = loop_kernel(arrays, sig, model_arrays, run_settings)

    def finish():
        return _assemble(arrays, x, records, reference_pass(), fs, L, dc, n_tail, nb, model_name, float(mu), bound,
                         band_hz, J, K)
    return BroadbandPending(records, float(mu), bound, finish, reference_pass)


def _coherence_note(coh_db: float, wiener_db: float) -> str:
    """A remark where the Welch coherence limit reads below the Wiener figure: no filter beats the true
    limit, so the estimate is biased low there (paths ringing over a fair part of a segment)."""
    if coh_db < wiener_db - 0.5:
        return " (a Welch estimate, biased low here: the Wiener filter does better, so the true limit is higher)"
    return ""


def _assemble(arrays, x, records, reference, fs, L, dc, n_tail, nb, model_name, mu, bound, band_hz, J, K):
    """The :class:`BroadbandResult` of a run from its records and the open-loop pass's."""
    n_done, diverged = int(records.n_done), bool(records.diverged)
    d_unc = np.asarray(reference.error)[:len(x)]
    tail_d = np.asarray(reference.tail_physical_error)
    tail_y = np.asarray(records.tail_physical_error)
    r_true = filtered_reference(arrays, x, dc)
    wiener = limits.wiener_optimum(r_true, d_unc, L, start=n_tail)
    ahead = limits.wiener_optimum(r_true, d_unc, L, lookahead=L // 2, start=n_tail) if L > 1 else wiener
    coh = limits.coherence_limit_db(x, d_unc, fs)
    band = None if band_hz is None else (float(band_hz[0]), float(band_hz[1]))
    lc = np.asarray(records.block_error_energy)
    n_lc = max(n_done // nb, 1)
    lc_db = 10 * np.log10(np.maximum(lc[:n_lc] / nb, 1e-300))
    lc_db_unc = 10 * np.log10(np.maximum(np.asarray(reference.block_error_energy)[:n_lc] / nb, 1e-300))
    if diverged:
        att = band_att = None
        rms_res = None
        verdict = (f"diverged at t = {n_done / fs:.4f} s (the error left the guard band); no attenuation figure; "
                   f"the {L}-tap Wiener optimum {wiener.attenuation_db:.1f} dB, coherence limit {coh:.1f} dB"
                   + _coherence_note(coh, wiener.attenuation_db))
    else:
        att = limits.band_attenuation_db(tail_d, tail_y, fs)
        band_att = None if band is None else limits.band_attenuation_db(tail_d, tail_y, fs, band)
        rms_res = float(np.sqrt(np.mean(tail_y ** 2)))
        verdict = (f"FxLMS {att:.1f} dB, the {L}-tap Wiener optimum {wiener.attenuation_db:.1f} dB, "
                   f"coherence limit {coh:.1f} dB" + _coherence_note(coh, wiener.attenuation_db)
                   + f" (0..{fs / 2:g} Hz, the last {TAIL_FRACTION:.0%} of the run)")
    return BroadbandResult(
        form="fir", fs_hz=fs, taps=L, model=model_name, mu=mu, mu_max=bound.mu_max, bound_rule=bound.rule,
        diverged=diverged, diverged_at_s=n_done / fs if diverged else None, verdict=verdict, band_hz=band,
        attenuation_db=[att], band_attenuation_db=band_att, wiener_attenuation_db=wiener.attenuation_db,
        band_wiener_attenuation_db=(None if band is None
                                    else limits.band_attenuation_db(tail_d, wiener.residual, fs, band)),
        wiener_lookahead_attenuation_db=ahead.attenuation_db, coherence_limit_db=coh,
        band_coherence_limit_db=None if band is None else limits.coherence_limit_db(x, d_unc, fs, band),
        rms_uncontrolled=float(np.sqrt(np.mean(tail_d ** 2))), rms_residual=rms_res, n_actuators=J, n_sensors=K,
        tail_t_s=(n_tail + np.arange(len(tail_y))) / fs, tail_e=tail_y, tail_e_uncontrolled=tail_d,
        lc_t_s=(np.arange(n_lc) + 0.5) * nb / fs, lc_db=lc_db, lc_db_uncontrolled=lc_db_unc,
        sensors=[{"attenuation_db": None if diverged else limits.band_attenuation_db(tail_d[:, k], tail_y[:, k], fs)}
                 for k in range(K)])
