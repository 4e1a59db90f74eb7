"""Controller kernels against their plain-Python references; validation; determinism."""
import numpy as np
import pytest

from controllers import _kernels as K
from avc import reference as R
from controllers.fxlms import (ControllerInputError, FxLMSConfig, SecondaryPathModel, fir_matching,
                               fir_response, identify_fir, run_fir_fxlms)

TOL = 1e-12


def _close(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.max(np.abs(a - b)) <= TOL * max(1.0, np.max(np.abs(b)))


@pytest.mark.parametrize("normalized,beta,noise", [(False, 0.0, False), (True, 0.05, True)])
def test_fir_kernel_equals_reference(normalized, beta, noise):
    rng = np.random.default_rng(1)
    n = 200
    x, d = rng.standard_normal(n), rng.standard_normal(n)
    s, sh = rng.standard_normal(6), rng.standard_normal(9)
    m2 = 0.1 * rng.standard_normal(n) if noise else np.zeros(0)
    mu = 0.5 if normalized else 0.01
    fast = K.fxlms_fir_batch(x, d, s, sh, 7, mu, beta, 1e-3, normalized, m2)
    slow = R.fxlms_fir_batch(x, d, s, sh, 7, mu, beta, 1e-3, normalized, m2)
    assert type(fast) is type(slow) is K.FirRecords
    for name in fast._fields:
        assert _close(getattr(fast, name), getattr(slow, name)), name


@pytest.mark.parametrize("normalized,beta", [(False, 0.0), (True, 0.1)])
def test_narrowband_kernel_equals_reference(normalized, beta):
    rng = np.random.default_rng(2)
    n, nh = 150, 3
    c, sn = rng.standard_normal((nh, n)), rng.standard_normal((nh, n))
    d, s = rng.standard_normal(n), rng.standard_normal(4)
    gr, gi = rng.standard_normal(nh), rng.standard_normal(nh)
    m2 = 0.1 * rng.standard_normal(n)
    fast = K.narrowband_batch(c, sn, d, s, gr, gi, 0.02, beta, 1e-3, normalized, m2)
    slow = R.narrowband_batch(c, sn, d, s, gr, gi, 0.02, beta, 1e-3, normalized, m2)
    assert type(fast) is type(slow) is K.NarrowbandRecords
    for name in fast._fields:
        assert _close(getattr(fast, name), getattr(slow, name)), name


def test_phasor_kernel_equals_reference():
    args = (0.3 - 0.7j, 0.8 * np.exp(0.4j), 0.9 * np.exp(0.1j), 3, 0.05, 0.01, 1.3, 120, 0.1j)
    fast, slow = K.phasor_lms_batch(*args), R.phasor_lms_batch(*args)
    assert type(fast) is type(slow) is K.PhasorRecords
    assert _close(fast.weights, slow.weights) and _close(fast.errors, slow.errors)


def test_nlms_identify_kernel_equals_reference_and_identifies():
    rng = np.random.default_rng(3)
    v = rng.standard_normal(3000)
    true = np.array([0.0, 0.5, -0.3, 0.1, 0.05])
    y = np.convolve(v, true)[:3000]
    a = K.nlms_identify(v[:200], y[:200], 8, 0.3, 1e-6)
    b = R.nlms_identify(v[:200], y[:200], 8, 0.3, 1e-6)
    assert _close(a.path_model, b.path_model) and _close(a.residual, b.residual)
    sh = identify_fir(v, y, 8, mu_bar=0.3)
    assert np.max(np.abs(sh[:5] - true)) < 1e-6 and np.max(np.abs(sh[5:])) < 1e-6


def test_fir_matching_is_exact_at_the_lines():
    rng = np.random.default_rng(4)
    ir = rng.standard_normal(100) * np.exp(-np.arange(100) / 20)
    om = np.array([0.1, 0.3, 1.1])
    tg = np.array([1 + 1j, -0.5j, 0.2])
    h = fir_matching(ir, 16, om, tg)
    assert np.max(np.abs(fir_response(h, om) - tg)) < 1e-12


def test_same_seed_same_result():
    x = np.random.default_rng(7).standard_normal(500)
    d = np.random.default_rng(8).standard_normal(500)
    r1 = run_fir_fxlms(x, d, [0.0, 1.0], [0.0, 1.0], 4, 0.01)
    r2 = run_fir_fxlms(x, d, [0.0, 1.0], [0.0, 1.0], 4, 0.01)
    assert all(np.array_equal(a, b) for a, b in zip(r1, r2))


@pytest.mark.parametrize("kw,field", [
    ({"form": "iir"}, "form"), ({"taps": 0}, "taps"), ({"mu": 0.0}, "mu"), ({"mu": -1.0}, "mu"),
    ({"mu": float("nan")}, "mu"), ({"leak": -0.1}, "leak"), ({"eps": 0.0}, "eps"),
    ({"harmonics": (0,)}, "harmonics"), ({"model": SecondaryPathModel(kind="magic")}, "model"),
    ({"model": SecondaryPathModel(fir_taps=0)}, "fir_taps"),
])
def test_bad_config_names_the_field(kw, field):
    with pytest.raises(ControllerInputError, match=field):
        FxLMSConfig(**kw).validate()


def test_run_fir_validates():
    with pytest.raises(ControllerInputError, match="mu"):
        run_fir_fxlms(np.zeros(5), np.zeros(5), [1.0], [1.0], 2, 0.0)
    with pytest.raises(ControllerInputError, match="taps"):
        run_fir_fxlms(np.zeros(5), np.zeros(5), [1.0], [1.0], 0, 0.1)
