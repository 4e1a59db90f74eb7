"""The broadband FIR FxLMS against an outside implementation: adafilt's sample-wise LMSFilter (adafilt
0.1, MIT, https://pypi.org/project/adafilt/) run as filtered-x LMS with FIR secondary paths
(``LMSFilter(x, d, sec_path_coeff=S, sec_path_est=S)``, error e = d - S y). The secondary path given to
it is the plant's own impulse response (with the computational delay), as many taps as the run has
samples, so it is exact over the run; d is avc's uncontrolled error. Its convention maps onto avc's
(e = d + S u, w <- (1 - mu beta) w - mu e r_hat) by u = -y and leakage = 1 - mu beta. The two then run
the same loop and agree to round-off."""
from __future__ import annotations

import control
import numpy as np
import pytest

import avc
from avc.engine.paths import impulse_responses

adafilt = pytest.importorskip("adafilt")

FS = 10_000.0
N = 1500


def _plant():
    """Two modes (700 and 2300 Hz, zeta 0.02 and 0.05) read as displacement: a secondary path that rings
    for the whole run, and a primary path of its own."""
    w, z = 2 * np.pi * np.array([700.0, 2300.0]), np.array([0.02, 0.05])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag(w ** 2), -np.diag(2 * z * w)]])
    B = np.array([[0, 0], [0, 0], [1.0e6, 0.4e6], [-0.6e6, 1.0e6]])
    C = np.array([[1.0, 0.8, 0.0, 0.0]])
    return avc.Plant.from_statespace(control.ss(A, B, C, np.zeros((1, 2))), fs_hz=FS, disturbance_inputs=[0],
                                     actuator_inputs=[1], error_outputs=[0])


@pytest.mark.parametrize("taps, leak", [(16, 0.0), (48, 0.0), (16, 2e-3)])
def test_avc_broadband_fir_equals_adafilt(taps, leak):
    """White reference, exact model, a fixed step (0.3 of avc's broadband bound, taken from a first run):
    avc's error equals adafilt's at every sample within 1e-12 of the peak error (measured ~1e-15), for
    16 and 48 taps and with leakage."""
    p = _plant()
    x = np.random.default_rng(4).standard_normal(N)
    d_in = np.concatenate([np.zeros(3), x[:-3]])          # the disturbance input: the reference, delayed
    mu = 0.3 * avc.fxlms(p, reference=x, disturbance=d_in, form="fir", taps=taps).mu_max
    run = avc.fxlms(p, reference=x, disturbance=d_in, form="fir", taps=taps, mu=mu, leak=leak)
    assert not run.diverged
    d = run.uncontrolled_error[:, 0]
    s = np.asarray(impulse_responses(p, N, 1))[0, 0]
    filt = adafilt.LMSFilter(taps, stepsize=mu, leakage=1.0 - mu * leak, normalized=False)
    _, _, e_ada, _ = filt(x, d, sec_path_coeff=s, sec_path_est=s)
    e = run.error[:, 0]
    assert np.max(np.abs(e)) > 0.1 * np.max(np.abs(d))      # a run that moves the error, not a trivial one
    np.testing.assert_allclose(e, e_ada, rtol=0, atol=1e-12 * np.max(np.abs(d)))
    np.testing.assert_allclose(run.weights[0], -filt.w, rtol=0, atol=1e-12 * np.max(np.abs(filt.w)))
