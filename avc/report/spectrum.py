"""Welch power spectral density in plain numpy, for the report figures.

``scipy.signal`` costs about 1.8 s to import (scipy 1.17 pulls in scipy.stats and more), which the
plots paid for two ``welch`` calls per figure; :func:`welch_psd` gives what
``scipy.signal.welch(x, fs=fs_hz, nperseg=nperseg)`` gives with every other argument at its default
(tests/test_spectrum.py checks it against scipy)."""
from __future__ import annotations

import numpy as np


def hann_periodic(n: int) -> np.ndarray:
    """scipy.signal.get_window("hann", n): the periodic (DFT-even) Hann window; ones for n <= 1."""
    if n <= 1:
        return np.ones(n)
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)


def welch_psd(x, fs_hz: float, nperseg: int):
    """One-sided PSD of a real signal by Welch's method, as ``scipy.signal.welch(x, fs=fs_hz,
    nperseg=nperseg)``: periodic Hann window of ``nperseg`` samples, 50 % overlap (``nperseg // 2``),
    each segment's mean removed, density scaling ``|X|^2 / (fs sum(w^2))``, every bin but DC (and
    Nyquist for an even ``nperseg``) doubled, the mean over the segments; samples past the last whole
    segment are not used. An ``nperseg`` longer than ``x`` is cut to ``len(x)`` (scipy warns).
    Returns ``(f [Hz], Pxx [x-unit^2/Hz])``, float64."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"welch_psd takes a 1-D signal, got shape {x.shape}")
    if np.iscomplexobj(x):
        raise ValueError("welch_psd takes a real signal")
    nperseg = int(nperseg)
    if nperseg < 1:
        raise ValueError(f"nperseg={nperseg} is not a positive integer")
    if len(x) == 0:
        return np.empty(0), np.empty(0)
    nperseg = min(nperseg, len(x))
    noverlap = nperseg // 2
    step = nperseg - noverlap
    n_seg = (len(x) - noverlap) // step
    win = hann_periodic(nperseg)
    seg = np.lib.stride_tricks.sliding_window_view(x, nperseg)[::step][:n_seg]
    seg = seg - seg.mean(axis=1, keepdims=True)           # detrend="constant"
    spec = np.fft.rfft(seg * win, axis=1)
    p = (spec.real ** 2 + spec.imag ** 2) / (fs_hz * np.sum(win * win))
    p[:, 1:-1 if nperseg % 2 == 0 else None] *= 2.0      # one-sided: DC (and Nyquist) once
    return np.fft.rfftfreq(nperseg, 1.0 / fs_hz), p.mean(axis=0)
