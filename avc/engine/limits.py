"""What a broadband feedforward run could have done at best: the figures beside its attenuation.

* :func:`band_attenuation_db`: the attenuation in a band, from Welch spectra of the uncontrolled and
  the controlled error (summed over the error sensors);
* :func:`wiener_optimum`: the best any fixed L-tap causal filter could do on the same record, the least
  squares of the filtered reference (through the true secondary path) against the uncontrolled error;
  with ``lookahead`` samples of non-causal taps it gives the cost of causality beside it;
* :func:`coherence_limit_db`: the limit a reference sets by its coherence with the disturbance,
  -10 log10[sum_k int (1 - gamma_k^2) S_dkdk df / sum_k int S_dkdk df] over the band: no filter on this
  reference, of any length or causality, removes the part of d the reference does not carry.

All take samples at ``fs_hz`` [Hz]; attenuations are in dB (positive: quieter).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy import signal

CHUNK_ROWS = 8192      # rows of the least-squares regression formed at a time (memory: rows x J L doubles)


def welch_segment(n: int) -> int:
    """The Welch segment length for an n-sample record: about n/16 (about 31 averages with the half
    overlap), a power of two between 256 and 65536 samples, never longer than the record. Two biases pull
    on it: few averages bias the coherence high (1 - gamma^2 low by about 1/averages: a limit of 10 dB
    reads about 0.2 dB high at 31 averages), and paths that ring for a fair part of a segment bias it low
    (a response decaying over tau samples leaves about tau/segment of 1 - gamma^2 on a fully coherent
    pair: a high limit then reads low)."""
    seg = 2 ** int(round(math.log2(max(n / 16.0, 1.0))))
    return int(min(max(seg, 256), 65536, n))


def _band(f, band_hz):
    lo, hi = (0.0, math.inf) if band_hz is None else band_hz
    return (f >= lo) & (f <= hi)


def band_power(e, fs_hz: float, band_hz=None, nperseg: int | None = None) -> float:
    """sum_k int_band S_ekek df of ``e`` (N,) or (N, K), Welch (Hann, half overlap) [unit^2]."""
    e = np.asarray(e, dtype=float)
    e = e[:, None] if e.ndim == 1 else e
    f, p = signal.welch(e, fs=fs_hz, nperseg=nperseg or welch_segment(len(e)), axis=0)
    sel = _band(f, band_hz)
    return float(np.sum(p[sel]) * (f[1] - f[0]))


def band_attenuation_db(d, e, fs_hz: float, band_hz=None, nperseg: int | None = None) -> float:
    """10 log10 of the uncontrolled error's band power ``d`` over the controlled error's ``e`` [dB]."""
    pd, pe = band_power(d, fs_hz, band_hz, nperseg), band_power(e, fs_hz, band_hz, nperseg)
    return 10.0 * math.log10(max(pd, 1e-300) / max(pe, 1e-300))


def coherence_limit_db(x, d, fs_hz: float, band_hz=None, nperseg: int | None = None) -> float:
    """The coherence limit of the reference ``x`` (N,) on the disturbance ``d`` (N,) or (N, K) over the band
    [dB]: -10 log10[sum_k int (1 - gamma_xdk^2) S_dkdk df / sum_k int S_dkdk df] (Welch estimates;
    for a white reference with sensor noise at SNR it is 10 log10(1 + SNR))."""
    d = np.asarray(d, dtype=float)
    d = d[:, None] if d.ndim == 1 else d
    seg = nperseg or welch_segment(len(d))
    num = den = 0.0
    for k in range(d.shape[1]):
        f, g2 = signal.coherence(x, d[:, k], fs=fs_hz, nperseg=seg)
        _, p = signal.welch(d[:, k], fs=fs_hz, nperseg=seg)
        sel = _band(f, band_hz)
        num += float(np.sum((1.0 - g2[sel]) * p[sel]))
        den += float(np.sum(p[sel]))
    return 10.0 * math.log10(max(den, 1e-300) / max(num, 1e-300 * max(den, 1e-300)))


class WienerOptimum(NamedTuple):
    """The L-tap least-squares filter of :func:`wiener_optimum` and what it leaves."""

    weights: np.ndarray        # (J, L + lookahead): taps on x(n + lookahead), ..., x(n - L + 1)
    residual: np.ndarray       # (N, K): d + sum_j r_kj * w_j, the error it leaves
    attenuation_db: float      # 10 log10(sum |d|^2 / sum |residual|^2) over the record [dB]


def _lagged(r, n0, n1, L, lookahead):
    """(n1 - n0, L + lookahead) rows [r(n + lookahead), ..., r(n - L + 1)] for n in [n0, n1) (0 outside)."""
    N = len(r)
    cols = L + lookahead
    idx = np.arange(n0, n1)[:, None] + lookahead - np.arange(cols)[None, :]
    ok = (idx >= 0) & (idx < N)
    out = np.zeros(idx.shape)
    out[ok] = r[idx[ok]]
    return out


def wiener_optimum(r, d, taps: int, lookahead: int = 0, start: int = 0) -> WienerOptimum:
    """The fixed filter of ``taps`` causal taps (plus ``lookahead`` non-causal ones) per actuator that
    minimises sum_{n >= start} sum_k |d_k(n) + sum_j (r_kj * w_j)(n)|^2, by least squares.

    ``r`` (K, J, N): the reference filtered by the true secondary paths (:mod:`avc.engine.filtered`);
    ``d`` (N, K): the uncontrolled error. The regression is formed CHUNK_ROWS rows at a time into a QR
    factor, then solved by least squares (a rank-deficient set, a reference that does not excite some
    taps, takes the minimum-norm solution). The residual and the attenuation are over n >= start."""
    r = np.asarray(r, dtype=float)
    d = np.asarray(d, dtype=float)
    d = d[:, None] if d.ndim == 1 else d
    K, J, N = r.shape
    cols = taps + lookahead
    n_w = J * cols
    # the least squares by a QR factor updated chunk by chunk (not the normal equations, whose condition
    # number is the square of the regression's: a coloured filtered reference made them lose digits)
    R = np.zeros((0, n_w))
    z = np.zeros(0)

    def rows(k, a, b):
        return np.hstack([_lagged(r[k, j], a, b, taps, lookahead) for j in range(J)])

    for a in range(start, N, CHUNK_ROWS):
        b = min(a + CHUNK_ROWS, N)
        for k in range(K):
            q, R = np.linalg.qr(np.vstack([R, rows(k, a, b)]))
            z = q.T @ np.concatenate([z, d[a:b, k]])
    w = -np.linalg.lstsq(R, z, rcond=None)[0]
    res = np.array(d[start:], dtype=float)
    for a in range(start, N, CHUNK_ROWS):
        b = min(a + CHUNK_ROWS, N)
        for k in range(K):
            res[a - start:b - start, k] += rows(k, a, b) @ w
    att = 10.0 * math.log10(max(float(np.sum(d[start:] ** 2)), 1e-300) / max(float(np.sum(res ** 2)), 1e-300))
    return WienerOptimum(weights=w.reshape(J, cols), residual=res, attenuation_db=att)
