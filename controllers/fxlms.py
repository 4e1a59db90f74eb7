"""FxLMS controllers: configuration objects, validation, secondary-path models, stability theory.

Three separate things (docs/fxlms.rst): the true plant S (lives in ``plant``), the model Shat
(:class:`SecondaryPathModel` and the arrays built from it here) and the controller W
(:class:`FxLMSConfig`, run by the kernels in ``controllers/_kernels.py``).

Sign convention: e = d + S*u; update w <- (1 - mu beta) w - mu e r_hat, r_hat = Shat * r.
Normalised: mu(n) = mu_bar / (eps + ||r_hat(n)||^2), eps > 0.

Forms:

* ``"fir"``: an FIR W of L taps on a real reference x(n) = sum_h cos(h phi_m) (+ m1); Shat is an
  FIR of M taps.
* ``"narrowband"``: two weights (cos, sin) per harmonic; Shat a complex gain per harmonic (or, for
  identified/online models, the cos/sin references filtered through the FIR model).

Units: mu in (signal units)^-2 of e*r_hat [for a force actuator and an acceleration error:
N / (m/s^2)^2 per sample when the reference is dimensionless]; frequencies in rad/sample inside.
This module imports neither ``plant`` nor ``avc``; bad input raises :class:`ControllerInputError`
(:mod:`controllers.errors`; the ``avc`` layer re-raises it as ``avc.errors.InputError``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers import _kernels
from controllers.errors import (ControllerInputError, ControllerStabilityError,  # noqa: F401 (re-exported)
                                ControllerTypeError)
# the standalone runs' named results (built by the kernels)
from controllers._kernels import FirRecords, IdentificationRecords, NarrowbandRecords, PhasorRecords  # noqa: F401

FORMS = ("fir", "narrowband")
MODELS = ("exact", "perturbed", "identified", "online", "fir")


def _num(name, v, lo=None, lo_open=False, allow_inf=False):
    param = name.split()[-1]         # "model gain_error" is the field gain_error of the model
    if isinstance(v, (bool, np.bool_, str, bytes)):
        raise ControllerTypeError(f"{name}: must be a number, got {v!r}", parameter=param)
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ControllerTypeError(f"{name}: must be a number, got {v!r}", parameter=param) from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ControllerInputError(f"{name}: must be finite, got {v}", parameter=param)
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise ControllerInputError(f"{name}: must be {'>' if lo_open else '>='} {lo}, got {v}", parameter=param)
    return v


@dataclass(frozen=True)
class SecondaryPathModel:
    """How the controller's model Shat of the secondary path is obtained.

    * ``kind``: "exact" (from the plant), "perturbed" (exact with ``gain_error`` (relative,
      Shat = (1 + gain_error) S), ``phase_error_deg`` (phi = arg S - arg Shat, so Shat = S e^{-j phi})
      and ``extra_delay`` samples), "identified" (offline NLMS with seeded white probe noise for
      ``id_duration_s`` [s] before control starts, FIR of ``fir_taps``), "online" (Eriksson-style:
      the auxiliary white noise keeps running during control and the FIR model keeps adapting;
      the control update uses the full error e, as Eriksson & Allie 1989), "fir" (the FIR form: the
      exact path's impulse response truncated to ``fir_taps`` taps and matched at the lines; "exact"
      in the FIR form filters the reference by the path's own recursion, nothing truncated).
    * ``probe_rms``: probe/auxiliary noise RMS [N] (None: chosen so that its response at the error
      sensor has ``probe_snr_db`` relative to the uncontrolled disturbance).
    """

    kind: str = "exact"
    gain_error: float = 0.0
    phase_error_deg: float = 0.0
    extra_delay: int = 0
    fir_taps: int = 64
    id_duration_s: float = 0.25
    id_mu: float = 0.05
    online_mu: float = 0.005
    probe_rms: float | None = None
    probe_snr_db: float = 20.0
    seed: int = 12345

    def validate(self) -> "SecondaryPathModel":
        if self.kind not in MODELS:
            raise ControllerInputError(f"model: must be one of {', '.join(MODELS)}, got {self.kind!r}",
                                       parameter="model")
        _num("model gain_error", self.gain_error, lo=-1.0, lo_open=True)
        _num("model phase_error_deg", self.phase_error_deg)
        if int(self.extra_delay) != self.extra_delay or self.extra_delay < 0:
            raise ControllerInputError(f"model extra_delay: must be an integer >= 0 samples, got {self.extra_delay}",
                                       parameter="extra_delay")
        if int(self.fir_taps) != self.fir_taps or self.fir_taps < 1:
            raise ControllerInputError(f"model fir_taps: must be an integer >= 1, got {self.fir_taps}",
                                       parameter="fir_taps")
        _num("model id_duration_s", self.id_duration_s, lo=0.0, lo_open=True)
        _num("model id_mu", self.id_mu, lo=0.0, lo_open=True)
        _num("model online_mu", self.online_mu, lo=0.0, lo_open=True)
        if self.probe_rms is not None:
            _num("model probe_rms", self.probe_rms, lo=0.0, lo_open=True)
        _num("model probe_snr_db", self.probe_snr_db)
        return self

    @property
    def perturbation(self) -> complex:
        """Shat/S at a frequency, apart from the extra delay: (1 + g) e^{-j phi}."""
        return (1.0 + self.gain_error) * np.exp(-1j * np.deg2rad(self.phase_error_deg))


@dataclass(frozen=True)
class FxLMSConfig:
    """One FxLMS controller.

    * ``form``: "fir" or "narrowband"; ``harmonics``: mesh harmonics controlled (1 = f_m).
    * ``taps``: L, FIR form only.
    * ``mu``: step size (None: ``mu_fraction`` of the stability bound, see ``avc.engine.bounds``);
      for ``normalized`` it is mu_bar (dimensionless) and mu(n) = mu_bar/(eps + ||r_hat||^2).
    * ``leak``: beta >= 0, w <- (1 - mu beta) w - ...
    * ``eps``: > 0, the normaliser's regulariser [(r_hat unit)^2].
    * ``model``: :class:`SecondaryPathModel`.
    * ``modified``: the modified FxLMS (narrowband form; docs/fxlms.rst): the update's error is the
      disturbance estimated with the model plus the error the current weights would give, which takes
      the path delay out of the adaptation loop.
    """

    form: str = "narrowband"
    harmonics: tuple = (1,)
    taps: int = 32
    mu: float | None = None
    mu_fraction: float = 0.3
    normalized: bool = False
    leak: float = 0.0
    eps: float = 1e-12
    model: SecondaryPathModel = field(default_factory=SecondaryPathModel)
    modified: bool = False

    def validate(self) -> "FxLMSConfig":
        if self.form not in FORMS:
            raise ControllerInputError(f"form: must be one of {', '.join(FORMS)}, got {self.form!r}", parameter="form")
        h = tuple(self.harmonics)
        if not h or any(not (isinstance(x, (int, float, np.integer, np.floating)) and math.isfinite(x) and x > 0)
                        for x in h) or len(set(h)) != len(h):
            raise ControllerInputError(f"harmonics: must be distinct positive numbers (orders of the reference "
                                       f"phase: 1, 2, 3 for mesh harmonics), got {h}", parameter="harmonics")
        if int(self.taps) != self.taps or self.taps < 1:
            raise ControllerInputError(f"taps: must be an integer >= 1, got {self.taps}", parameter="taps")
        if self.mu is not None:
            _num("mu", self.mu, lo=0.0, lo_open=True)
        _num("mu_fraction", self.mu_fraction, lo=0.0, lo_open=True)
        if self.mu_fraction >= 1.0:
            raise ControllerStabilityError(f"mu_fraction: must be < 1 (a fraction of the bound), got {self.mu_fraction}",
                                           parameter="mu_fraction")
        _num("leak", self.leak, lo=0.0)
        _num("eps", self.eps, lo=0.0, lo_open=True)
        if not isinstance(self.model, SecondaryPathModel):
            raise ControllerInputError("model: must be a SecondaryPathModel", parameter="model")
        self.model.validate()
        if not isinstance(self.modified, (bool, np.bool_)):
            raise ControllerTypeError(f"modified: must be True or False, got {self.modified!r}", parameter="modified")
        if self.modified and self.form != "narrowband":
            raise ControllerInputError("modified: the modified FxLMS is built for the narrowband form only",
                                       parameter="modified")
        if self.modified and self.model.kind in ("identified", "online", "fir"):
            raise ControllerInputError(f"modified: needs a model given from the plant (exact or perturbed), not "
                                       f"{self.model.kind!r}", parameter="modified")
        return self


# ----------------------------------------------------------------------------- theory

def phasor_a_max(delay: int, phase_error_rad: float = 0.0) -> float:
    """Largest a = mu |S||Shat| A^2 for which z^{D+1} - z^D + a e^{j phi} = 0 has all roots inside
    the unit circle (the phasor tonal loop, docs/fxlms.rst), in closed form:

        a_max(D, phi) = 2 sin((pi/2 - |phi|)/(2D + 1)),  0 for |phi| >= 90 deg.

    Derivation: at a = 0 the roots are z = 1 and D roots at 0; for small a the root near 1 is
    z = 1 - a e^{j phi}, inside iff |phi| < 90 deg (else no a > 0 is stable). A root on z = e^{j theta}
    needs z^D (z - 1) = -a e^{j phi}; with z - 1 = 2j sin(theta/2) e^{j theta/2}, the modulus gives
    a = 2 |sin(theta/2)| and the phase (D + 1/2) theta + sign(theta) pi/2 = phi + pi (mod 2 pi). The
    crossing with the smallest |theta|, hence the smallest a, is |theta| = (pi/2 - |phi|)/(D + 1/2)
    (theta < 0 for phi >= 0). phi = 0: 2 sin(pi/(2(2D + 1))). Checked against the root-radius
    bisection avc.reference.phasor_a_max_bisect.
    """
    D = int(delay)
    if D < 0:
        raise ControllerInputError(f"delay: must be >= 0 samples, got {delay}", parameter="delay")
    phi = float(phase_error_rad)
    if abs(phi) >= np.pi / 2:
        return 0.0
    if phi == 0.0:
        return 2.0 * math.sin(math.pi / (2.0 * (2 * D + 1)))
    return 2.0 * math.sin((0.5 * math.pi - abs(phi)) / (2 * D + 1))


def phasor_root_radius(delay: int, a: float, phase_error_rad: float = 0.0) -> float:
    """max |z| over the roots of z^{D+1} - z^D + a e^{j phi} = 0."""
    D = int(delay)
    coef = np.zeros(D + 2, dtype=complex)
    coef[0] = 1.0
    coef[1] = -1.0
    coef[-1] += a * np.exp(1j * phase_error_rad)
    return float(np.max(np.abs(np.roots(coef))))


def lms_misadjustment(mu: float, tr_r: float) -> float:
    """M = (mu trR/2) / (1 - mu trR/2) for the update w <- w - mu e x (docs/fxlms.rst)."""
    x = 0.5 * mu * tr_r
    return x / (1.0 - x)


def leakage_ratio(beta: float, amp: float, s_abs: float, form: str = "narrowband") -> float:
    """|W_beta|/|W_opt| with an exact model: 1/(1 + k beta/(A^2 |S|^2)); k = 2 for the real
    two-weight form (cos/sin of amplitude A: mean square A^2/2), k = 1 for the phasor form."""
    k = 2.0 if form == "narrowband" else 1.0
    return 1.0 / (1.0 + k * beta / (amp * amp * s_abs * s_abs))


# ----------------------------------------------------------------------------- models

def fir_matching(ir: np.ndarray, taps: int, omegas_rad: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """An FIR of ``taps`` taps: the impulse response ``ir`` truncated, plus the minimum-norm
    correction that makes its frequency response equal ``targets`` exactly at ``omegas_rad``
    [rad/sample] (possible when taps >= 2 per frequency). Used for the exact/perturbed FIR model."""
    taps = int(taps)
    h = np.zeros(taps)
    m = min(taps, len(ir))
    h[:m] = ir[:m]
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    tg = np.atleast_1d(np.asarray(targets, dtype=complex))
    k = np.arange(taps)
    E = np.exp(-1j * om[:, None] * k[None, :])  # (n_f, taps)
    A = np.vstack([E.real, E.imag])
    r = np.concatenate([(tg - E @ h).real, (tg - E @ h).imag])
    dh, *_ = np.linalg.lstsq(A, r, rcond=None)
    return h + dh


def fir_response(fir: np.ndarray, omegas_rad) -> np.ndarray:
    """Frequency response sum_k fir[k] e^{-j w k} at ``omegas_rad`` [rad/sample]."""
    k = np.arange(len(fir))
    return np.exp(-1j * np.outer(np.atleast_1d(omegas_rad), k)) @ np.asarray(fir, dtype=float)


def identify_fir(v: np.ndarray, y: np.ndarray, taps: int, mu_bar: float = 0.05, eps: float = 1e-12) -> np.ndarray:
    """Offline FIR identification of the path v -> y by normalised LMS (numba kernel)."""
    v = np.ascontiguousarray(v, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    if v.shape != y.shape or v.ndim != 1:
        raise ControllerInputError(f"v, y: must be 1-D of equal length, got {v.shape} and {y.shape}",
                                   parameter="v")
    if int(taps) < 1:
        raise ControllerInputError(f"taps: must be >= 1, got {taps}", parameter="taps")
    sh, _ = _kernels.nlms_identify(v, y, int(taps), _num("mu_bar", mu_bar, lo=0.0, lo_open=True),
                                   _num("eps", eps, lo=0.0, lo_open=True))
    return sh


# ----------------------------------------------------------------------------- standalone runs

def run_fir_fxlms(x, d, s, shat, taps: int, mu: float, leak: float = 0.0, normalized: bool = False,
                  eps: float = 1e-12, m2=None):
    """FIR FxLMS against an FIR secondary path ``s`` (no modal plant): returns :class:`FirRecords`
    (error, command, weights).

    Used for the LMS theory checks (misadjustment, Wiener/noise results). Units follow x, d."""
    x = np.ascontiguousarray(x, dtype=float)
    d = np.ascontiguousarray(d, dtype=float)
    if x.shape != d.shape or x.ndim != 1:
        raise ControllerInputError(f"x, d: must be 1-D of equal length, got {x.shape} and {d.shape}",
                                   parameter="x")
    if int(taps) != taps or taps < 1:
        raise ControllerInputError(f"taps: must be an integer >= 1, got {taps}", parameter="taps")
    mu = _num("mu", mu, lo=0.0, lo_open=True)
    leak = _num("leak", leak, lo=0.0)
    eps = _num("eps", eps, lo=0.0, lo_open=True)
    m2 = np.zeros(0) if m2 is None else np.ascontiguousarray(m2, dtype=float)
    return _kernels.fxlms_fir_batch(x, d, np.ascontiguousarray(s, dtype=float),
                                    np.ascontiguousarray(shat, dtype=float), int(taps), mu, leak, eps,
                                    bool(normalized), m2)


def run_narrowband(c, sn, d, s, shat_gain, mu: float, leak: float = 0.0, normalized: bool = False,
                   eps: float = 1e-12, m2=None):
    """Narrowband (two weights per harmonic) FxLMS against an FIR secondary path: :class:`NarrowbandRecords`
    (error, command, a, b).
    The controller's complex weight per harmonic is W = a - j b (u = Re(W e^{j h phi}))."""
    c = np.ascontiguousarray(np.atleast_2d(c), dtype=float)
    sn = np.ascontiguousarray(np.atleast_2d(sn), dtype=float)
    g = np.atleast_1d(np.asarray(shat_gain, dtype=complex))
    if c.shape != sn.shape or g.shape[0] != c.shape[0]:
        raise ControllerInputError("c, sn: must be (H, N) and shat_gain (H,)", parameter="c")
    mu = _num("mu", mu, lo=0.0, lo_open=True)
    m2 = np.zeros(0) if m2 is None else np.ascontiguousarray(m2, dtype=float)
    return _kernels.narrowband_batch(c, sn, np.ascontiguousarray(d, dtype=float), np.ascontiguousarray(s, dtype=float),
                                     np.ascontiguousarray(g.real), np.ascontiguousarray(g.imag), mu,
                                     _num("leak", leak, lo=0.0), _num("eps", eps, lo=0.0, lo_open=True),
                                     bool(normalized), m2)


def run_phasor(d_c: complex, s_c: complex, shat_c: complex, delay: int, mu: float, n_steps: int,
               leak: float = 0.0, amp: float = 1.0, w0: complex = 0j):
    """The phasor tonal loop (rotating frame): returns :class:`PhasorRecords` (the W and E histories)."""
    if int(delay) < 0:
        raise ControllerInputError(f"delay: must be >= 0, got {delay}", parameter="delay")
    return _kernels.phasor_lms_batch(complex(d_c), complex(s_c), complex(shat_c), int(delay),
                                     _num("mu", mu, lo=0.0, lo_open=True), _num("leak", leak, lo=0.0),
                                     float(amp), int(n_steps), complex(w0))
