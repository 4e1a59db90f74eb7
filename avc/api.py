"""The library's FxLMS on any linear plant: :func:`fxlms` and its frozen result :class:`FxLMSRun`.

Conventions (the same as the rotor studies and :mod:`controllers.steps`):

* the plant has disturbance inputs d, actuator inputs u (J) and error outputs e (K):
  e(n) = P d + S u, sampled, the actuator command held over each sample (ZOH) and applied after the
  computational delay D_c (``delay_samples``, default 1 sample: S = z^{-D_c} H_eu);
* the controller minimises the mean square error: every weight update is
  w_j <- (1 - mu beta_j) w_j - mu_eff sum_k e_k r_hat_kj, r_hat the reference filtered by the model
  Shat_kj; at convergence (exact model, no leakage, one actuator and one sensor) the command at a line
  is u = -(P/S) d, the textbook cancelling solution;
* ``form="narrowband"``: two weights (cos, sin) per line and actuator; ``form="fir"``: L taps per
  actuator on one reference signal.

Units: those of the plant's inputs and outputs; frequencies in Hz.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from avc import checks
from avc.engine.drive import array_drive
from avc.engine.loop import start_closed_loop
from avc.engine.paths import check_controllable, model_override
from avc.errors import InputError, InputTypeError
from avc.studies.fxlms import DEFAULT_TAPS
from controllers.fxlms import FxLMSConfig, SecondaryPathModel
from plant.loop import Plant

FORMS = ("fir", "narrowband")
WEIGHT_RECORDS = 1000       # weight vectors a run keeps by default (avc.fxlms' weight_every)
MIN_SAMPLES = 16                 # the shortest disturbance record a run takes
MAX_DELAY_SAMPLES = 1000         # the scenario's time.delay_samples range
LINES_MU_FRACTION = 0.3          # the default mu / mu_max on lines
BROADBAND_MU_FRACTION = 0.1      # ... on a broadband reference: the step also sets the misadjustment there


@dataclass(frozen=True, eq=False)
class FxLMSRun:
    """The result of :func:`fxlms`.

    The per-sample records and the weights come straight from the loop; the figures judged against
    the uncontrolled error (``attenuation_db``, ``verdict``, ``result``) are assembled at the first
    access: only then is the open-loop reference pass run (once), so a run whose figures are not
    asked for costs the loop alone.

    Attributes
    ----------
    error : ndarray, shape (N, K)
        The measured error at every sample (with sensor noise if any).
    command : ndarray, shape (N, J)
        The actuator command at every sample (what the plant received, after the delay and the limits).
    weights : ndarray, shape (J, nw)
        The final weights (FIR: taps; narrowband: cos block then sin block per line).
    weight_history : ndarray, shape (n, J, nw)
        The weights every ``weight_every`` samples.
    frequencies_hz : tuple
    mu, mu_max : float
        The step size used and the computed bound (None when not computed).
    fs_hz : float
        The sample rate [Hz]; ``time_s`` and ``uncontrolled_error`` (computed when first asked for)
        give the time vector and the error without control beside ``error``.
    diverged : bool
        The error or the command left the guard band (the records stop there): ``|e|`` above 1e3 times the
        uncontrolled error's peak (without sensor noise or identification: an l1 bound of it from the
        disturbance's peak so far), or ``|u|`` above 1e6 times the force that peak needs.
    attenuation_db : list of float
        Per line (``frequencies_hz``) the level of the uncontrolled minus the controlled error at sensor
        0 over the steady tail [dB]; for an FIR run without lines, one broadband figure.
    verdict : str
    result : avc.engine.result.ClosedLoopResult
        The engine's full result (levels per sensor and actuator, convergence, histories).
    """

    error: np.ndarray
    command: np.ndarray
    weights: np.ndarray
    weight_history: np.ndarray
    frequencies_hz: tuple
    mu: float
    mu_max: float | None
    diverged: bool
    fs_hz: float
    _pending: object = field(repr=False)   # avc.engine.loop.PendingRun: assembles ``result`` when first asked

    @property
    def time_s(self) -> np.ndarray:
        """(N,): the time of each sample of ``error`` and ``command`` [s], from 0."""
        return np.arange(self.error.shape[0]) / self.fs_hz

    @property
    def uncontrolled_error(self) -> np.ndarray:
        """(N, K): the error without control, beside ``error`` (the same disturbance and reference, the
        controller off, no sensor noise). The open-loop pass runs at the first access (once, shared
        with ``result``), so a run that does not ask for it pays nothing."""
        return np.asarray(self._pending.reference().error[:self.error.shape[0]])

    def __repr__(self) -> str:
        """One short line: the form, the shape of the run, its lines and attenuation (the arrays stay
        attributes)."""
        r = self.result
        att = ", ".join("n/a" if a is None else f"{a:.1f}" for a in r.attenuation_db)
        lines = ", ".join(f"{f:g}" for f in self.frequencies_hz)
        return (f"FxLMSRun(form={r.form!r}, samples={self.error.shape[0]}, actuators={self.command.shape[1]}, "
                f"sensors={self.error.shape[1]}, lines_hz=[{lines}], attenuation_db=[{att}], "
                f"diverged={self.diverged})")

    @property
    def result(self):
        """The engine's ClosedLoopResult (assembled at the first access, with the reference pass)."""
        return self._pending.result()

    @property
    def attenuation_db(self) -> list:
        return self.result.attenuation_db

    @property
    def verdict(self) -> str:
        return self.result.verdict

    @property
    def limits(self):
        """A broadband run's figures and limits (:class:`avc.engine.broadband.BroadbandResult`: attenuation over
        the band and in ``band_hz``, the Wiener optimum, the coherence limit); None for a run on lines."""
        return self.result if not self.frequencies_hz else None

    def to_dict(self) -> dict:
        r = self.result
        if not self.frequencies_hz:
            return {**r.to_dict(), "frequencies_hz": [], "n_samples": int(len(self.error)),
                    "weights": self.weights.tolist()}
        return {"form": r.form, "frequencies_hz": list(self.frequencies_hz), "mu": self.mu, "mu_max": self.mu_max,
                "attenuation_db": self.attenuation_db, "verdict": self.verdict, "diverged": self.diverged,
                "converged_s": r.converged_s, "n_actuators": r.n_actuators, "n_sensors": r.n_sensors,
                "sensors": r.sensors, "actuators": r.actuators, "fs_hz": r.fs_hz, "n_samples": int(len(self.error)),
                "weights": self.weights.tolist()}

    def to_json(self) -> str:
        """The scalar results and final weights as JSON (no per-sample arrays)."""
        from avc.io import to_jsonable

        return json.dumps(to_jsonable(self.to_dict()), allow_nan=False)


def _check_work(plant, disturbance, form, taps, n_lines, weight_every, allow_large, extra_bytes_per_sample=0.0):
    """The run's estimated time and memory against :mod:`avc.worklimits` (before any array of the run)."""
    from avc import worklimits

    J, K = len(plant.actuator_inputs), len(plant.error_outputs)
    n = np.shape(disturbance)[0] if np.ndim(disturbance) else 0
    whole = isinstance(taps, (int, np.integer)) and not isinstance(taps, bool)
    nw = (float(taps) if whole else 1.0) if form == "fir" else 2.0 * n_lines   # (a bad taps is refused later)
    every = int(weight_every) if int(weight_every) == weight_every and weight_every > 0 else 0
    est = worklimits.closed_loop(n, plant.n_blocks, len(plant.disturbance_inputs) + J + K, nw, J * K,
                                 n_lines=n_lines, weight_history_every=every, n_actuators=J,
                                 inputs=(("taps", taps),) if form == "fir" else (("frequencies_hz", f"{n_lines} lines"),),
                                 extra_bytes_per_sample=extra_bytes_per_sample)
    worklimits.check(est, allow_large)


def _leak_and_start(leak, initial_weights):
    """(leak as an array of betas >= 0, the start weights as a 2-D array or None), checked."""
    if isinstance(leak, (bool, np.bool_)):
        raise InputTypeError(f"leak: expected a number >= 0 or one per actuator, got {leak!r}", parameter="leak")
    leak_arr = checks.real_array(leak, "leak", (0, 1))
    if np.any(leak_arr < 0):
        raise InputError(f"leak: every beta must be >= 0, got {leak_arr.tolist()}", parameter="leak")
    if initial_weights is not None:
        initial_weights = checks.real_array(initial_weights, "initial_weights", 2)
    return leak_arr, initial_weights


def fxlms(plant, reference=None, disturbance=None, *, form: str = "fir", frequencies_hz=None, taps: int | None = None,
          model="exact", mu=None, mu_fraction: float | None = None, leak=0.0, normalized: bool = False,
          initial_weights=None, delay_samples: int = 1, snr_err_db: float = math.inf, seed: int = 0,
          weight_every: int | None = None, check_stability: bool = True, allow_large: bool = False,
          model_taps: int = 64, band_hz=None, modified: bool = False) -> FxLMSRun:
    """Filtered-X LMS on a linear plant, sample by sample (the fused numba loop of avc.engine).

    Parameters
    ----------
    plant : plant.loop.Plant
        The loop plant with its roles (see :meth:`plant.loop.Plant.from_statespace`,
        :meth:`~plant.loop.Plant.from_modal`, :func:`avc.rotor_plant`).
    reference : array_like, shape (N,), optional
        The FIR form's reference samples (default: the sum of unit cosines at ``frequencies_hz``). Without
        ``frequencies_hz`` the FIR form runs on this reference alone (broadband: any signal, no lines),
        and the result carries the limits of :mod:`avc.engine.limits` beside its attenuation.
    disturbance : array_like, shape (N,) or (N, n_disturbance)
        Samples entering the plant's disturbance inputs (held over each sample).
    form : {"fir", "narrowband"}
    frequencies_hz : sequence of float
        The lines [Hz]: the narrowband references cos/sin(2 pi f n T) (required for that form); for the
        FIR form the lines where the bound and the line attenuation are taken (and a truncated model is
        matched). Leave it out for a broadband FIR run on ``reference``.
    taps : int, optional
        L, the FIR form's taps (default 32). The narrowband form has none (two weights per line and
        actuator) and refuses them rather than ignore them.
    model : "exact", "fir", ndarray or plant.loop.Plant
        The controller's model Shat of the secondary path: "exact" (from ``plant``: in the FIR form the
        reference is filtered by the path's own modal recursion, nothing truncated; in the narrowband
        form its gains at the lines), "fir" (FIR form: the path's impulse response truncated to
        ``model_taps`` taps, matched at the lines where there are lines), an FIR array ((M,) for one path,
        or (K, J, M)), complex per-line gains ((K, J, lines)), or another Plant (a model plant: its
        secondary path is used).
    mu : float, optional
        Step size; default ``mu_fraction`` of the computed stability bound.
    mu_fraction : float, optional
        In (0, 1): the default mu as a fraction of the bound. Default 0.3 on lines and 0.1 for a broadband
        run, where the step also sets the misadjustment (about 11 % excess error at 0.1 of 2/tr R).
    leak : float or sequence
        Leakage beta >= 0, or one per actuator, in absolute units: each update multiplies the weights
        by 1 - mu beta, so mu beta must stay below 1 (refused otherwise); far less already costs
        attenuation (on a two-mode plant, mu beta = 1.3e-4 held the line at 17 dB instead of 54 dB).
    normalized : bool
        NLMS-style step mu / (eps + ||r_hat||^2).
    initial_weights : array_like, shape (J, nw), optional
        Start weights (nw = taps, or 2 x lines for narrowband).
    delay_samples : int
        Computational delay D_c >= 1.
    snr_err_db : float
        Sensor noise re the uncontrolled error power [dB] (inf: none), seeded by ``seed``.
    weight_every : int, optional
        Record the weights every this many samples (0: never). Default: about 1000 records over the
        run (every ceil(N / WEIGHT_RECORDS) samples), so a default run keeps no megabytes of weights
        nobody asked for; 1 keeps every sample's.
    check_stability : bool
        Refuse a ``mu`` beyond the bound.
    model_taps : int
        M, the length of the truncated model ``model="fir"`` [samples].
    band_hz : (float, float), optional
        A broadband run's band (lo, hi) [Hz] for the band figures of its result (``band_attenuation_db``,
        ``band_wiener_attenuation_db``, ``band_coherence_limit_db``).
    modified : bool
        The modified FxLMS (narrowband form; docs/fxlms.rst): the update's error is the disturbance
        estimated with the model plus the error the current weights would give, so the path delay leaves
        the adaptation loop. The model is then an FIR (the plant's impulse response, cut where its l1 tail
        is below 1e-6 of its norm, times a short factor that puts a given per-line model error exactly at
        the lines; or the FIR array given) and the bound is ``2 / sum |Shat|^2``.
    allow_large : bool
        Run even when the estimated time or memory (samples x lines or taps, the weight history) is
        above the limits of :mod:`avc.worklimits`; without it such a call raises
        :class:`avc.errors.WorkLimitError` with the estimate, before anything large is allocated.

    Returns
    -------
    FxLMSRun

    Raises
    ------
    avc.InputError, avc.InputTypeError
        A wrong value or type, checked before the run (the ``parameter`` attribute names the argument;
        counts take any integer, not a bool or 1.5; ``seed`` in 0..2**63-1; ``snr_err_db`` in
        -100..300 dB or inf; ``delay_samples`` in 1..1000; ``disturbance`` at least 16 samples), or a
        plant whose actuators reach some error output, or some actuator reaches none, only through an
        identically zero path.
    avc.StabilityError
        ``mu`` beyond the stability bound (with ``check_stability``).

    Examples
    --------
    >>> import control, numpy as np, avc
    >>> wn, z = 2 * np.pi * 200.0, 0.05                 # one mode; inputs [disturbance, actuator]
    >>> sys = control.ss([[0, 1], [-wn**2, -2*z*wn]], [[0, 0], [1, 0.5]], [[1, 0]], [[0, 0]])
    >>> plant = avc.Plant.from_statespace(sys, fs_hz=20_000, disturbance_inputs=[0],
    ...                                   actuator_inputs=[1], error_outputs=[0])
    >>> n = np.arange(20_000)
    >>> d = np.cos(2 * np.pi * 150.0 * n / 20_000)
    >>> run = avc.fxlms(plant, disturbance=d, form="narrowband", frequencies_hz=[150.0])
    >>> bool(run.attenuation_db[0] > 60), run.command.shape
    (True, (20000, 1))
    """
    checks.instance(plant, "plant", Plant, "a Plant (avc.Plant.from_statespace / from_modal, avc.rotor_plant)")
    form = checks.choice(form, "form", FORMS)
    if form == "narrowband" and taps is not None:
        raise InputError(f"taps: the narrowband form has no taps (two weights per line and actuator), got "
                         f"taps={taps!r}; give taps with form='fir' only", parameter="taps")
    broadband = form == "fir" and frequencies_hz is None
    if broadband and reference is None:
        raise InputError("reference: a broadband FIR run (no frequencies_hz) needs the reference samples",
                         parameter="reference")
    # the numbers both paths take, checked once
    taps = checks.count(DEFAULT_TAPS if taps is None else taps, "taps", 1)
    if mu is not None:
        mu = checks.number(mu, "mu", 0.0, lo_open=True)
    if mu_fraction is None:
        mu_fraction = BROADBAND_MU_FRACTION if broadband else LINES_MU_FRACTION
    mu_fraction = checks.number(mu_fraction, "mu_fraction", 0.0, 1.0, lo_open=True, hi_open=True)
    normalized = checks.flag(normalized, "normalized")
    delay_samples = checks.count(delay_samples, "delay_samples", 1, MAX_DELAY_SAMPLES)
    snr_err_db = checks.snr_db(snr_err_db, "snr_err_db")
    seed = checks.seed(seed)
    check_stability = checks.flag(check_stability, "check_stability")
    modified = checks.flag(modified, "modified")
    if modified and form != "narrowband":
        raise InputError("modified: the modified FxLMS is built for the narrowband form (form='narrowband')",
                         parameter="modified")
    if broadband:
        return _broadband(plant, reference, disturbance, taps=taps, model=model, model_taps=model_taps, mu=mu,
                          mu_fraction=mu_fraction, leak=leak, normalized=normalized, initial_weights=initial_weights,
                          delay_samples=delay_samples, snr_err_db=snr_err_db, seed=seed, weight_every=weight_every,
                          check_stability=check_stability, allow_large=allow_large, band_hz=band_hz)
    fl = list(checks.frequencies_hz(frequencies_hz, "frequencies_hz", plant.fs_hz))
    f = np.asarray(fl)
    if weight_every is None:
        n_samples = np.shape(disturbance)[0] if np.ndim(disturbance) else 0
        weight_every = max(1, -(-n_samples // WEIGHT_RECORDS))
    weight_every = checks.count(weight_every, "weight_every", 0)
    if not isinstance(model, (str, Plant, np.ndarray, list, tuple)):
        raise InputTypeError(f"model: 'exact', an FIR array, a Plant or per-line gains, got {type(model).__name__}",
                             parameter="model")
    if disturbance is None:
        raise InputError("disturbance: give the disturbance samples, (N,) or (N, n_disturbance)",
                         parameter="disturbance")
    n_min = MIN_SAMPLES
    disturbance = checks.signal(disturbance, "disturbance", max(len(plant.disturbance_inputs), 1), n_min)
    if reference is not None:
        if form != "fir":
            raise InputError("reference: only the FIR form takes a reference; the narrowband form makes its own "
                             "cos/sin at frequencies_hz", parameter="reference")
        reference = checks.signal(reference, "reference", 1, n_min)[:, 0]
        if len(reference) != len(disturbance):
            raise InputError(f"reference: {len(reference)} samples, the disturbance has {len(disturbance)}",
                             parameter="reference")
    leak_arr, initial_weights = _leak_and_start(leak, initial_weights)
    check_controllable(plant)
    J, K = len(plant.actuator_inputs), len(plant.error_outputs)
    _check_work(plant, disturbance, form, taps, len(fl), weight_every, allow_large)
    base = min(fl)
    orders = tuple(x / base for x in fl)   # lines as orders of the lowest: phase 2 pi f_min n T
    model_taps = checks.count(model_taps, "model_taps", 1)
    truncated = isinstance(model, str) and model == "fir"
    if truncated and form != "fir":
        raise InputError("model: 'fir' (a truncated impulse response) is a model of the FIR form; the narrowband "
                         "form takes 'exact', per-line gains or a Plant", parameter="model")
    kind = None if truncated else model_override(model, J, K, len(f))
    if form == "fir" and reference is None:
        nn = len(np.asarray(disturbance))
        reference = np.sum(np.cos(2 * np.pi * np.outer(f, np.arange(nn)) / plant.fs_hz), axis=0)
    drive = array_drive(plant.fs_hz, disturbance, reference if form == "fir" else None,
                        n_disturbance=len(plant.disturbance_inputs), base_hz=base, check_samples=False)
    leaks = np.atleast_1d(leak_arr) if leak_arr.ndim else None
    cfg = FxLMSConfig(form=form, harmonics=orders, taps=int(taps), mu=mu, mu_fraction=float(mu_fraction),
                      normalized=bool(normalized), modified=modified,
                      leak=float(leak_arr) if leaks is None else (float(leaks[0]) if leaks.size == 1 else 0.0),
                      model=SecondaryPathModel(kind="fir" if truncated else "exact", fir_taps=int(model_taps),
                                               seed=seed + 1))
    engine_kw = {}
    if kind is not None:
        engine_kw["model_override"] = kind
    pending = start_closed_loop(plant, drive, cfg, delay_samples=delay_samples, snr_err_db=snr_err_db, seed=seed,
                                leaks=None if leaks is None or leaks.size == 1 else leaks,
                                initial_weights=initial_weights,
                                weight_history=int(weight_every), check_stability=check_stability, full_records=True,
                                tail_s=None, lazy_reference=True, **engine_kw)
    records = pending.records
    n_done = int(records.n_done)
    return FxLMSRun(error=records.error[:n_done], command=records.force[:n_done], weights=np.asarray(records.weights),
                    weight_history=np.asarray(records.weight_history), frequencies_hz=tuple(fl), mu=pending.mu,
                    mu_max=None if pending.bound is None else pending.bound.mu_max, diverged=bool(records.diverged),
                    fs_hz=float(plant.fs_hz), _pending=pending)


def _broadband(plant, reference, disturbance, *, taps, model, model_taps, mu, mu_fraction, leak, normalized,
               initial_weights, delay_samples, snr_err_db, seed, weight_every, check_stability, allow_large,
               band_hz) -> FxLMSRun:
    """:func:`fxlms` in the FIR form without lines (the numbers both forms take already checked by it): its
    own checks, then :func:`avc.engine.broadband.start_broadband`."""
    from avc.engine.broadband import start_broadband

    model_taps = checks.count(model_taps, "model_taps", 1)
    if disturbance is None:
        raise InputError("disturbance: give the disturbance samples, (N,) or (N, n_disturbance)",
                         parameter="disturbance")
    disturbance = checks.signal(disturbance, "disturbance", max(len(plant.disturbance_inputs), 1), MIN_SAMPLES)
    reference = checks.signal(reference, "reference", 1, MIN_SAMPLES)[:, 0]
    if len(reference) != len(disturbance):
        raise InputError(f"reference: {len(reference)} samples, the disturbance has {len(disturbance)}",
                         parameter="reference")
    if weight_every is None:
        weight_every = max(1, -(-len(disturbance) // WEIGHT_RECORDS))
    weight_every = checks.count(weight_every, "weight_every", 0)
    if band_hz is not None:
        band = checks.real_array(band_hz, "band_hz", (1,))
        if band.shape != (2,) or not (0.0 <= band[0] < band[1]):
            raise InputError(f"band_hz: a pair (lo, hi) [Hz] with 0 <= lo < hi, got {band_hz!r}", parameter="band_hz")
        band_hz = (float(band[0]), float(band[1]))
    leak_arr, initial_weights = _leak_and_start(leak, initial_weights)
    check_controllable(plant)
    J, K = len(plant.actuator_inputs), len(plant.error_outputs)
    if leak_arr.ndim and leak_arr.size not in (1, J):
        raise InputError(f"leak: give one value or one per actuator ({J}), got {leak_arr.size}", parameter="leak")
    # besides the loop's records: the model's and the true path's filtered references (K J each), the
    # open-loop pass's full records (K + 2 J) and the reference, 8 bytes a value
    _check_work(plant, disturbance, "fir", taps, 0, weight_every, allow_large,
                extra_bytes_per_sample=8.0 * (2 * J * K + K + 2 * J + 1))
    if isinstance(model, str):
        if model not in ("exact", "fir"):
            raise InputError(f"model: 'exact', 'fir', an FIR array or a Plant, got {model!r}", parameter="model")
        spec = ("exact", None) if model == "exact" else ("truncated", int(model_taps))
    elif isinstance(model, Plant):
        spec = ("plant", model)
    else:
        if np.iscomplexobj(np.asarray(model)):
            raise InputError("model: per-line gains need frequencies_hz; a broadband run takes 'exact', 'fir', "
                             "an FIR array or a Plant", parameter="model")
        spec = model_override(model, J, K, 0)
    d = np.asarray(disturbance, dtype=float)
    d = d[:, None] if d.ndim == 1 else d
    if not np.all(np.isfinite(d)):
        raise InputError("disturbance: every sample must be finite", parameter="disturbance")
    pending = start_broadband(plant, reference, d, taps=taps, model=spec, mu=mu, mu_fraction=mu_fraction,
                              normalized=normalized, leaks=np.broadcast_to(leak_arr, (J,)) if leak_arr.size else None,
                              delay_samples=delay_samples, snr_err_db=snr_err_db, seed=seed,
                              weight_every=weight_every, initial_weights=initial_weights,
                              check_stability=check_stability, band_hz=band_hz)
    records = pending.records
    n_done = int(records.n_done)
    return FxLMSRun(error=records.error[:n_done], command=records.force[:n_done], weights=np.asarray(records.weights),
                    weight_history=np.asarray(records.weight_history), frequencies_hz=(), mu=pending.mu,
                    mu_max=pending.bound.mu_max, diverged=bool(records.diverged), fs_hz=float(plant.fs_hz),
                    _pending=pending)
