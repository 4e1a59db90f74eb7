"""avc.report.spectrum.welch_psd against scipy.signal.welch (the independent reference, imported here
only: the report path must not import scipy.signal), and two properties that need no reference."""
from __future__ import annotations

import numpy as np
import pytest

from avc.report.spectrum import hann_periodic, welch_psd


def _noise(n, seed=0):
    return np.random.default_rng(seed).standard_normal(n) + 0.3   # a mean: the detrend matters


@pytest.mark.parametrize("n, nperseg", [
    (4096, 512),        # even nperseg, len a multiple of the step (256)
    (4096 + 77, 512),   # even, not a multiple: the tail past the last whole segment is dropped
    (3000, 301),        # odd nperseg (step 151), not a multiple
    (151 * 20 + 150, 301),   # odd, len - noverlap a multiple of the step
    (4096, 4096),       # nperseg == len(x): one segment
    (999, 999),         # odd, one segment
    (10, 3), (5, 2), (7, 1),
])
def test_matches_scipy_welch(n, nperseg):
    from scipy.signal import welch

    x = _noise(n, seed=n)
    fs = 5120.0
    f, p = welch_psd(x, fs, nperseg)
    f_ref, p_ref = welch(x, fs=fs, nperseg=nperseg)
    assert f.shape == f_ref.shape and p.shape == p_ref.shape and p.dtype == np.float64
    np.testing.assert_allclose(f, f_ref, rtol=1e-12, atol=0)
    np.testing.assert_allclose(p, p_ref, rtol=1e-12, atol=0)


def test_nperseg_longer_than_signal_is_cut_like_scipy():
    from scipy.signal import welch

    x = _noise(300)
    with pytest.warns(UserWarning):
        f_ref, p_ref = welch(x, fs=1000.0, nperseg=4096)
    f, p = welch_psd(x, 1000.0, 4096)
    np.testing.assert_allclose(f, f_ref, rtol=1e-12)
    np.testing.assert_allclose(p, p_ref, rtol=1e-12, atol=0)


def test_window_is_scipys_periodic_hann():
    from scipy.signal import get_window

    for n in (1, 2, 7, 64, 301):
        np.testing.assert_allclose(hann_periodic(n), get_window("hann", n), rtol=0, atol=1e-15)


def test_parseval_white_noise():
    """sum(P) df is the variance of zero-mean white noise: the Hann window's scaling by sum(w^2) keeps
    the power. Averaging ~ 2 * 255 half-overlapped segments of 2^17 samples, the estimate's relative
    scatter is ~ 1/sqrt(n) ~ 0.3 %: 2 % is a generous bound (a wrong factor of 2, or sum(w)^2 in place
    of n sum(w^2), is far outside it)."""
    fs = 2000.0
    x = 1.7 * np.random.default_rng(1).standard_normal(2 ** 17)
    f, p = welch_psd(x, fs, 1024)
    df = f[1] - f[0]
    assert df == pytest.approx(fs / 1024, rel=1e-12)
    assert np.sum(p) * df == pytest.approx(np.mean(x ** 2), rel=0.02)


def test_tone_peak_at_its_frequency():
    """A 300 Hz tone on a bin (fs / nperseg = 5 Hz) peaks in that bin, and its power sum(P) df over
    the peak's main lobe (+-2 bins of the Hann window) is A^2 / 2 within 1 %."""
    fs, n_seg, a, f0 = 5120.0, 1024, 0.8, 300.0
    t = np.arange(20 * n_seg) / fs
    x = a * np.sin(2 * np.pi * f0 * t) + 1e-4 * np.random.default_rng(2).standard_normal(len(t))
    f, p = welch_psd(x, fs, n_seg)
    k = int(np.argmax(p))
    assert f[k] == pytest.approx(f0, abs=1e-9)
    df = f[1] - f[0]
    assert np.sum(p[k - 2:k + 3]) * df == pytest.approx(a ** 2 / 2, rel=0.01)


def test_report_path_does_not_import_scipy_signal():
    """The compare and fxlms figures use welch_psd: building the report modules pulls in no scipy.signal."""
    import subprocess
    import sys

    code = ("import sys; import avc.report.compare_plots, avc.report.compare, avc.report.fxlms, avc.cli.fxlms; "
            "print(any(m == 'scipy.signal' or m.startswith('scipy.signal.') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr
