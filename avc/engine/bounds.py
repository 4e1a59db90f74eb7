"""Step-size bounds of the loop: the exact narrowband bound (the unit-circle crossing of
:mod:`controllers.stability`, for one actuator and one sensor and for several; the dense poles of the
multichannel notch loop are its reference in the tests and, on request, its check), the phasor rule
beside it, the FIR form's conservative bound, and the classical model-error condition (every eigenvalue
of Shat^H S with a positive real part) of a multichannel loop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, partial

import numpy as np

from avc.engine.paths import secondary_path, siso_arrays
from avc.errors import InputError, StabilityError, translate_errors
from avc.threads import blas_threads
from controllers.fxlms import phasor_a_max
from controllers.stability import multichannel_bound, narrowband_mu_max

#: with verify, the structured multichannel mu_max is accepted if the dense loop is stable at (1 - VERIFY_REL) mu_max
VERIFY_REL = 1e-6


@dataclass(frozen=True)
class StabilityBound:
    """mu_max and the default mu for one controller on one plant (see :func:`stability_bound`).

    ``mu_max`` is the bound used (``method``); ``mu_max_phasor`` the phasor-rule value beside it;
    ``model_eigs`` per harmonic the eigenvalues of Shat^H S (multichannel: all must have Re > 0);
    ``radius_at_default`` (multichannel) the spectral radius of the loop at mu_fraction times the narrowband
    mu_max, exact: one dense eigenvalue problem (dearer than the bound itself), solved at its first reading
    and kept; ``radius_of`` the function that solves it (None: one actuator
    and one sensor)."""

    mu_max: float
    mu_default: float
    mu_max_phasor: float
    method: str
    a_max: tuple
    delay_samples: int
    effective_delay_samples: tuple
    phase_error_deg: tuple
    rule: str
    model_eigs: tuple = ()
    radius_of: object = field(default=None, repr=False, compare=False)

    @cached_property
    def radius_at_default(self) -> float | None:
        return None if self.radius_of is None else float(self.radius_of())


def _group_delay_samples(plant, f_hz) -> np.ndarray:
    """(K, J, n_f) group delay [samples] of each secondary path H_kj (without D_c) at f_hz."""
    df = 1e-3 * np.maximum(f_hz, 1.0)
    h1 = secondary_path(plant, f_hz - df, 0)
    h2 = secondary_path(plant, f_hz + df, 0)
    dphi = np.angle(h2 / h1)
    return np.moveaxis(-dphi / (2 * np.pi * 2 * df[:, None, None]) * plant.fs_hz, 0, -1)


def multichannel_loop_matrix(arrays, omegas_rad, shat, mu: float, delay_samples: int = 1,
                             leak_factor: float = 1.0) -> np.ndarray:
    """State matrix of the J x K narrowband loop (plant blocks, one delay line per actuator, controller).

    With tonal references the two-weight controllers are exactly the LTI transfer matrix
    G_jk(z) = -mu sum_h [Re(conj(Shat_kjh) p_h) z - Re(Shat_kjh)] / (z^2 - 2 cos(w_h) z + 1). It is realised
    minimally for the stability test: with K <= J two notch states per (sensor, harmonic), driven by e_k
    (controllable canonical form), feeding every actuator; with K > J two states per (actuator, harmonic)
    fed by every sensor (observable canonical form). The other realisation would carry modes exactly on
    the unit circle (weight directions the error cannot move: uncontrollable, not dynamics of the loop).
    For J = K = 1 it equals :func:`avc.engine.paths.notch_loop_matrix`.

    ``leak_factor`` lam = 1 - mu beta (the kernel's ``LoopSettings.leak``): a weight update that keeps lam of
    the weights weighs the error k samples back by lam^(k-1), so the controller becomes G(z / lam) / lam:
    the notch poles move in to lam e^{+-j w} (denominator z^2 - 2 lam cos(w) z + lam^2, constant term of the
    numerator times lam)."""
    lam = float(leak_factor)
    a, bu, ce, deu = arrays.a, arrays.bu, arrays.ce, arrays.deu
    J, K = bu.shape[0], ce.shape[0]
    seen = np.any(ce != 0, axis=(0, 1))
    driven = np.any(bu != 0, axis=(0, 1))
    keep = seen & driven
    n = int(keep.sum())
    D = int(delay_samples)
    if D < 1:   # the delay line holds the command D samples; D = 0 would write onto a plant state
        raise InputError(f"delay_samples: must be >= 1 (the computational delay), got {delay_samples}",
                         parameter="delay_samples")
    om = np.atleast_1d(omegas_rad)
    nh = len(om)
    per_sensor = K <= J
    nc = 2 * nh * (K if per_sensor else J)
    ns = 2 * n + J * D + nc
    A = np.zeros((ns, ns))
    idx = np.arange(n)
    A[idx, idx], A[idx, n + idx] = a[0][keep], a[1][keep]
    A[n + idx, idx], A[n + idx, n + idx] = a[2][keep], a[3][keep]
    iz = 2 * n
    for j in range(J):
        zj = iz + j * D                      # delay line of actuator j: z_1..z_D, f_j = z_D
        A[idx, zj + D - 1] = bu[j, 0][keep]
        A[n + idx, zj + D - 1] = bu[j, 1][keep]
        for m in range(1, D):
            A[zj + m, zj + m - 1] = 1.0
    ig = iz + J * D
    rows_e = []   # e_k = C_k x + sum_j deu_kj f_j as a row over the state
    for k in range(K):
        r = np.zeros(ns)
        r[:n], r[n:2 * n] = ce[k, 0][keep], ce[k, 1][keep]
        for j in range(J):
            r[iz + j * D + D - 1] += deu[k, j]
        rows_e.append(r)
    for h in range(nh):
        p = np.exp(1j * om[h])
        cw = 2 * lam * np.cos(om[h])
        n1 = -mu * np.real(np.conj(shat[:, :, h]) * p)    # (K, J): numerator z-coefficient
        n0 = lam * mu * np.real(shat[:, :, h])             # (K, J): constant (with the sign of -mu (.. - Re))
        if per_sensor:
            for k in range(K):
                r = ig + 2 * (k * nh + h)
                A[r, r], A[r, r + 1], A[r + 1, r] = cw, -lam * lam, 1.0
                A[r] += rows_e[k]
                for j in range(J):
                    A[iz + j * D, r] += n1[k, j]
                    A[iz + j * D, r + 1] += n0[k, j]
        else:
            for j in range(J):
                r = ig + 2 * (j * nh + h)
                # observable form: eta(n+1) = [[cw, 1], [-lam^2, 0]] eta + [n1; n0] e, u_j += eta_1
                A[r, r], A[r, r + 1], A[r + 1, r] = cw, 1.0, -lam * lam
                for k in range(K):
                    A[r] += n1[k, j] * rows_e[k]
                    A[r + 1] += n0[k, j] * rows_e[k]
                A[iz + j * D, r] += 1.0
    return A


def _radius(A) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def _radius_at(arrays, om, shat, mu: float, delay: int) -> float:
    """Spectral radius of the multichannel loop at mu (one BLAS thread: never dependent on the count)."""
    with blas_threads():
        return _radius(multichannel_loop_matrix(arrays, om, shat, mu, delay))


def _dense_mu_max(arrays, om, shat, delay, mu_guess: float, rel: float = 1e-3) -> float:
    """Bisection of the multichannel loop's spectral radius on mu (to ``rel``, from below; about 15 dense
    eigenvalue problems at rel = 1e-3): the slow reference of :func:`multichannel_mu_max`."""
    def stable(mu):
        return _radius(multichannel_loop_matrix(arrays, om, shat, mu, delay)) < 1.0 - 1e-12

    lo, hi = 0.0, float(mu_guess)
    while stable(hi):
        lo, hi = hi, hi * 4.0
        if hi > 1e30:
            return math.inf
    if lo == 0.0:
        tiny = hi
        for _ in range(60):
            tiny *= 0.25
            if stable(tiny):
                lo = tiny
                break
        else:
            return 0.0
        hi = lo * 4.0
    while hi / lo > 1.0 + rel:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


@translate_errors
def multichannel_mu_max(arrays, om, shat, delay, mu_guess: float, verify: bool = False) -> float:
    """mu_max of the J x K narrowband loop, exact: the unit-circle crossing of
    :func:`controllers.stability.multichannel_bound`. As for one
    actuator and one sensor, no dense eigenvalue problem is solved by default: the structured bound
    agrees with the dense reference (the spectral-radius bisection, to 1e-10) within 6.4e-10 on every
    case of tests/test_multichannel_bound.py (rotor pairs, two sensors, harmonics, delays 1-3, model
    phase and gain errors, a plant with feedthrough). ``verify``: check it by ONE dense eigenvalue
    problem too (the loop of :func:`multichannel_loop_matrix` must be stable at (1 - VERIFY_REL) mu_max:
    a crossing the grid missed would show here; it costs about twice the bound itself) and fall back to
    the dense bisection :func:`_dense_mu_max` (to 0.1 %, slower still) where it fails. "No
    crossing" (only a guard: see the module docstring of :mod:`controllers.stability`) always falls
    back to it; 0 ("plant unstable", or a notch branch that moves outward) is exact as it stands.
    ``om`` (H,) [rad/sample], ``shat`` (K, J, H)."""
    b = multichannel_bound(arrays.a, arrays.bu, arrays.ce, arrays.deu, int(delay), om, shat)
    if b.mu_max == 0.0:
        return 0.0
    if math.isfinite(b.mu_max):
        if not verify:
            return b.mu_max
        below = multichannel_loop_matrix(arrays, om, shat, b.mu_max * (1.0 - VERIFY_REL), delay)
        if _radius(below) < 1.0 - 1e-12:          # the criterion of _dense_mu_max
            return b.mu_max
    return _dense_mu_max(arrays, om, shat, delay, mu_guess=mu_guess)     # no crossing, or the check failed


def stability_bound(plant, arrays, config, f_hz: float, delay_samples: int = 1, shat_gains=None,
                    method: str = "exact", ref_noise_power: float = 0.0, verify: bool = False) -> StabilityBound:
    """:func:`compute_stability_bound`, kept per plant (:meth:`plant.loop.Plant.memo`, keyed by the lines,
    the model gains and the settings): a second run on the same plant and lines (another seed,
    disturbance record or step size) does not solve for the same bound again. ``arrays`` must be the
    plant's own (:func:`avc.engine.arrays.loop_arrays`); a refused loop is not kept."""
    m = config.model
    sh = None if shat_gains is None else np.ascontiguousarray(shat_gains, dtype=complex)
    key = ("stability_bound", float(f_hz), int(delay_samples), method, float(ref_noise_power), bool(verify),
           config.form, tuple(float(x) for x in config.harmonics), int(config.taps), bool(config.normalized),
           float(config.eps), float(config.mu_fraction),
           (complex(m.perturbation), int(m.extra_delay)) if sh is None else (sh.shape, sh.tobytes()))

    def make():
        with blas_threads():     # the multichannel bound's dense eigenvalues: never dependent on the thread count
            return compute_stability_bound(plant, arrays, config, f_hz, delay_samples, shat_gains, method,
                                           ref_noise_power, verify)
    return plant.memo(key, make)


@translate_errors
def compute_stability_bound(plant, arrays, config, f_hz: float, delay_samples: int = 1, shat_gains=None,
                            method: str = "exact", ref_noise_power: float = 0.0,
                            verify: bool = False) -> StabilityBound:
    """Step-size bound from the secondary paths at the controlled harmonics of base frequency ``f_hz``.

    * ``method="phasor"`` (docs/fxlms.rst): a = mu |S||Shat| A^2 < a_max(D, phi), a_max closed form,
      D = D_c + the path's group delay at the line (a resonance's slow envelope acts as delay); the
      real two-weight form adapts at half the phasor rate: mu_max = 2 a_max/(|S||Shat|). It treats S
      as gain plus delay, so on a resonant plant it can be an order of magnitude optimistic.
    * ``method="exact"`` (default): the two-weight form with a tonal reference is exactly an LTI notch
      filter, so the loop's poles give mu_max: for one actuator and one sensor by the unit-circle
      crossing condition (:func:`controllers.stability.narrowband_mu_max`, exact), for several by its
      multichannel form (:func:`multichannel_mu_max`, exact; with ``verify`` also checked against the
      dense poles of :func:`multichannel_loop_matrix`).
    * FIR form (a stated conservative bound): L taps act like the two-weight form with mu_nb = mu L/2;
      we take half: mu_max_fir = 0.5 (2/L) mu_max_nb, and at most 2/trR_hat,
      trR_hat = L (sum |Shat|^2/2 + m1 power sum |Shat|^2).
    * normalised: the same bound on mu_bar = mu (eps + ||r_hat||^2).
    * multichannel: the classical condition on the model error, every eigenvalue of Shat_h^H S_h
      (J x J) with a positive real part, is checked first (StabilityError naming the harmonic).
    Default mu = ``config.mu_fraction`` * mu_max.
    """
    if method not in ("exact", "phasor"):
        raise InputError(f"method must be 'exact' or 'phasor', got {method!r}", parameter="method")
    J, K = arrays.bu.shape[0], arrays.ce.shape[0]
    harm = np.asarray(config.harmonics, dtype=float)
    f = harm * float(f_hz)
    om = 2 * np.pi * f / plant.fs_hz
    s = np.moveaxis(secondary_path(plant, f, delay_samples), 0, -1)           # (K, J, H)
    model = config.model
    sh = s * model.perturbation * np.exp(-1j * om * model.extra_delay) if shat_gains is None \
        else np.asarray(shat_gains, dtype=complex).reshape(K, J, len(harm))
    gd = np.maximum(0, np.round(_group_delay_samples(plant, f))).astype(int)  # (K, J, H)
    d_eff = delay_samples + gd
    phi = np.angle(s / sh)
    a_max = np.vectorize(lambda d, p: phasor_a_max(int(d), float(p)))(d_eff, phi)
    eigs = []
    if J * K > 1:
        for h in range(len(harm)):
            ev = np.linalg.eigvals(sh[:, :, h].conj().T @ s[:, :, h])
            eigs.append(tuple(complex(x) for x in ev))
            # J > K: Shat^H S has rank K, its J - K zero eigenvalues are the weight directions S does not
            # see (no forcing reaches them: they neither adapt nor drift); judge the nonzero ones
            live = ev[np.abs(ev) > 1e-9 * max(float(np.max(np.abs(ev))), 1e-300)]
            if live.size == 0 or np.any(live.real <= 0):
                bad = live[np.argmin(live.real)] if live.size else 0j
                raise StabilityError(f"harmonic {harm[h]:g}: an eigenvalue of Shat^H S has Re <= 0 "
                                     f"({bad:.3g}); the multichannel loop diverges at any mu "
                                     "(the model error is too large)")
    elif np.any(a_max <= 0):
        bad = np.rad2deg(phi[a_max <= 0])
        raise StabilityError(f"model phase error {bad[0]:.1f} deg at harmonic {harm[np.any(a_max <= 0, axis=(0, 1))][0]:g}: "
                             "|phi| >= 90 deg diverges at any mu")
    # phasor rule per path, the most restrictive path and harmonic (one actuator per path, no coupling)
    with np.errstate(divide="ignore"):
        mu_path = np.where(a_max > 0, 2.0 * a_max / (np.abs(s) * np.abs(sh)), np.inf)
    mu_nb_phasor = float(np.min(mu_path)) / (J * K if J * K > 1 else 1)
    radius = None
    if method == "exact":
        if J * K == 1:
            mu_nb = narrowband_mu_max(*siso_arrays(arrays), int(delay_samples), om, sh[0, 0])
        else:
            mu_nb = multichannel_mu_max(arrays, om, sh, delay_samples, mu_guess=mu_nb_phasor, verify=verify)
            radius = partial(_radius_at, arrays, om, sh, config.mu_fraction * mu_nb, delay_samples)
        if mu_nb <= 0:
            raise StabilityError("no mu > 0 keeps the loop stable (" + _why_unstable(arrays) + ")")
    else:
        mu_nb = mu_nb_phasor
    norm_sh = float(np.sum(np.abs(sh) ** 2))
    if config.form == "narrowband":
        mu_max, mu_ph = mu_nb, mu_nb_phasor
        norm = norm_sh
        rule = f"narrowband, {method}: " + ("closed-loop poles of the LTI notch-filter equivalent"
                                             if method == "exact" else "mu_max = 2 a_max(D_eff, phi)/(|S||Shat|)")
    else:
        tr = config.taps * (norm_sh / 2.0 + ref_noise_power * norm_sh)
        mu_max = min(0.5 * 2.0 / config.taps * mu_nb, 2.0 / tr)
        mu_ph = min(0.5 * 2.0 / config.taps * mu_nb_phasor, 2.0 / tr)
        norm = tr
        rule = (f"fir, {method}: mu_max = min(0.5 (2/L) mu_max_nb, 2/trR_hat) (conservative: the 0.5 halves the "
                "two-weight equivalent on purpose)")
    if config.normalized:
        mu_max *= config.eps + norm
        mu_ph *= config.eps + norm
        rule += "; normalised: on mu_bar"
    return StabilityBound(mu_max=float(mu_max), mu_default=config.mu_fraction * float(mu_max),
                          mu_max_phasor=float(mu_ph), method=method, a_max=tuple(a_max.ravel().tolist()),
                          delay_samples=int(delay_samples),
                          effective_delay_samples=tuple(int(x) for x in d_eff.ravel()),
                          phase_error_deg=tuple(np.rad2deg(phi).ravel().tolist()), rule=rule,
                          model_eigs=tuple(eigs), radius_of=radius)



def _why_unstable(arrays) -> str:
    """Why no step is stable, in words: a plant pole on the unit circle that the loop couples (a rigid-body
    mode the actuators drive and the errors see), or else the phase at the line."""
    a = arrays.a
    tr, det = a[0] + a[3], a[0] * a[3] - a[1] * a[2]
    on_circle = (np.abs(det - 1.0) < 1e-12) & (tr >= 2.0 - 1e-12)   # both poles at z = 1 (a ZOH rigid mode)
    seen = np.any(arrays.ce[:, 0] != 0, axis=0) | np.any(arrays.ce[:, 1] != 0, axis=0)
    driven = np.any(arrays.bu[:, 0] != 0, axis=0) | np.any(arrays.bu[:, 1] != 0, axis=0)
    if np.any(on_circle & seen & driven):
        return ("the plant has a double pole at z = 1, a rigid-body mode that the actuators drive and the errors "
                "see, if only by round-off: read the error as an acceleration, or leave that mode out of the plant")
    return "the model's phase error, or the path's phase at the line, puts a notch branch outside the unit circle"


@translate_errors
def exact_mu_max(arrays, omegas_rad, shat_gains, delay_samples: int = 1, k: int = 0, j: int = 0) -> float:
    """mu_max of the real two-weight narrowband loop on the path j -> k, exact (the unit-circle crossing
    of :func:`controllers.stability.narrowband_mu_max`; 0: no mu > 0 stable, inf: every mu)."""
    return narrowband_mu_max(*siso_arrays(arrays, k, j), int(delay_samples), omegas_rad, shat_gains)


@dataclass(frozen=True)
class BroadbandBound:
    """The broadband FIR form's step bound (:func:`broadband_fir_bound`): ``mu_max`` and ``mu_default``
    (``mu_fraction`` of it; mu_bar for the normalised form), the filtered reference's power
    ``filtered_power`` (sum over the actuator-sensor pairs of the mean square of r_hat_kj), the largest
    eigenvalue ``lambda_max`` of its J L x J L correlation matrix, and the path delay
    ``path_delay_samples`` it used."""

    mu_max: float
    mu_default: float
    filtered_power: float
    lambda_max: float
    path_delay_samples: int
    rule: str


def path_delay_samples(ir) -> int:
    """The secondary path's delay delta [samples] in the broadband bound: per path the energy centroid of
    its impulse response, sum_n n s(n)^2 / sum_n s(n)^2 (``ir`` (K, J, n), the computational delay
    included), rounded, the largest over the paths. A pure delay gives its length; a resonance of
    damping zeta at omega about 1/(2 zeta omega T), half its group delay at the peak: the slow envelope
    of a resonant path delays the error's answer to a weight change as a pure delay would."""
    ir = np.asarray(ir, dtype=float)
    e = ir ** 2
    n = np.arange(ir.shape[2])
    cen = np.sum(e * n, axis=2) / np.maximum(np.sum(e, axis=2), 1e-300)
    return int(round(float(np.max(cen))))


def filtered_correlation(r_hat, taps: int) -> np.ndarray:
    """(J L, J L) the correlation matrix R of the update's regressor: R[(j, l), (j', l')] =
    sum_k mean(r_kj(n - l) r_kj'(n - l')), from the biased correlation estimates of ``r_hat`` (K, J, N)
    (block Toeplitz; positive semi-definite)."""
    K, J, N = r_hat.shape
    L = int(taps)
    nfft = 1 << int(math.ceil(math.log2(2 * N)))
    spec = np.fft.rfft(r_hat, nfft, axis=2)                                  # (K, J, nf)
    cross = np.fft.irfft(np.einsum("kaf,kbf->abf", np.conj(spec), spec), nfft, axis=2) / N  # phi_ab(m)
    R = np.zeros((J * L, J * L))
    lags = np.arange(L)[None, :] - np.arange(L)[:, None]                     # l' - l
    for a in range(J):
        for b in range(J):
            R[a * L:(a + 1) * L, b * L:(b + 1) * L] = cross[a, b][lags % nfft]
    return R


def broadband_fir_bound(r_hat, taps: int, ir, normalized: bool = False, eps: float = 1.0,
                        mu_fraction: float = 0.3) -> BroadbandBound:
    """The FIR form's step bound for any reference, from the filtered reference and the path delay:

        mu_max = min(2 / tr R, a_max(delta) / lambda_max(R)),  a_max(delta) = 2 sin(pi / (2 (2 delta + 1))).

    R is the correlation matrix of the model's filtered reference ``r_hat`` (K, J, N) over the L = ``taps``
    taps of every actuator (:func:`filtered_correlation`), tr R = L P with P = sum_kj mean(r_hat_kj^2).
    2/tr R is the LMS mean-square bound (Widrow); a_max/lambda_max is the delayed-LMS bound on the
    slowest-decaying, most excited weight mode: with the error delta samples behind the weights it obeys
    w(n+1) = w(n) - mu lambda w(n - delta), stable for mu lambda < a_max(delta) (Long, Ling and Proakis,
    IEEE Trans. ASSP 37(9), 1989; the phasor rule of :func:`controllers.fxlms.phasor_a_max`). delta is
    the path delay of :func:`path_delay_samples` from ``ir``. Normalised: the same bound on
    mu_bar = mu (eps + tr R). An estimate, not a proof: the bisected divergence onsets of
    tests/test_broadband_bound.py stand beside it."""
    r_hat = np.asarray(r_hat, dtype=float)
    power = float(np.sum(np.mean(r_hat ** 2, axis=2)))
    if not power > 0:
        raise StabilityError("the filtered reference is zero: the reference does not reach the error sensors "
                             "through the model; no step size adapts")
    delta = path_delay_samples(ir)
    tr = int(taps) * power
    with blas_threads():
        lam = float(np.linalg.eigvalsh(filtered_correlation(r_hat, taps))[-1])
    a_max = phasor_a_max(delta)
    mu_max = min(2.0 / tr, a_max / max(lam, 1e-300))
    rule = (f"fir, broadband: mu_max = min(2/trR, a_max(delta)/lambda_max(R)), delta = {delta} samples "
            "(delayed LMS, Long, Ling and Proakis 1989)")
    if normalized:
        mu_max *= eps + tr
        rule += "; normalised: on mu_bar"
    return BroadbandBound(mu_max=float(mu_max), mu_default=float(mu_fraction * mu_max), filtered_power=power,
                          lambda_max=lam, path_delay_samples=delta, rule=rule)
