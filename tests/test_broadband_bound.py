"""The broadband FIR bound (avc.engine.bounds.broadband_fir_bound) beside the divergence onset it
predicts, on three plants: the FE rotor (concept c1_force, TE as disturbance and reference), the
two-mode python-control plant of tests/test_broadband_fir.py, and a one-mode plant at zeta = 0.01.

Onset criterion: a run of N_RUN samples with a white reference (the disturbance the same samples
through the primary path), L = 32 taps, the exact model, diverges when the loop's guard stops it or the
RMS error over its last tenth is above 10 x the uncontrolled RMS there; the onset is the smallest mu at
which any of the seeds 0-4 diverges, bisected (geometrically) to 5 %. The bound is never scaled to the
ratio: what it is and where it comes from is in its docstring."""
import control
import numpy as np
import pytest

import avc
from test_broadband_fir import _plant, _two_mode_ss

FS = 20_000.0
N_RUN = 200_000
SEEDS = range(5)
TAPS = 32


def _one_mode(z=0.01):
    wn = 2 * np.pi * 300.0
    sys_c = control.ss([[0, 1], [-wn ** 2, -2 * z * wn]], [[0, 0], [1, 0.5]], [[wn ** 2, 0]], [[0, 0]])
    return avc.Plant.from_statespace(sys_c, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1], error_outputs=[0])


def _plants():
    return {"rotor c1_force": (avc.rotor_plant(avc.load_scenario(), "c1_force"), 1e-6),   # TE [m]
            "two-mode": (_plant(_two_mode_ss(), 1, 1), 1.0),
            "zeta 0.01": (_one_mode(), 1.0)}


def _diverges(p, x, mu) -> bool:
    r = avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=TAPS, mu=mu, check_stability=False,
                  weight_every=0)
    if r.diverged:
        return True
    tail = len(x) // 10
    return bool(np.sqrt(np.mean(r.error[-tail:] ** 2)) > 10 * np.sqrt(np.mean(r.uncontrolled_error[-tail:] ** 2)))


@pytest.mark.parametrize("name", ["rotor c1_force", "two-mode", "zeta 0.01"])
def test_the_default_step_converges(name):
    """At the default step (0.3 of the bound) one seed's 5e4-sample run neither diverges nor amplifies
    (attenuation over the band > 0 dB)."""
    p, scale = _plants()[name]
    x = scale * np.random.default_rng(0).standard_normal(50_000)
    run = avc.fxlms(p, reference=x, disturbance=x, form="fir", taps=TAPS)
    assert not run.diverged and run.limits.attenuation_db[0] > 0.0, run.limits.verdict


@pytest.mark.parametrize("name", ["rotor c1_force", "two-mode", "zeta 0.01"])
def test_bound_over_bisected_onset(name):
    """bound / onset in [0.3, 1] (measured: rotor 0.62, two-mode 0.55, zeta 0.01 0.92; about 12 s for the
    three, numba's loop at some 1e7 samples/s)."""
    p, scale = _plants()[name]
    xs = [scale * np.random.default_rng(s).standard_normal(N_RUN) for s in SEEDS]
    bound = avc.fxlms(p, reference=xs[0], disturbance=xs[0], form="fir", taps=TAPS, weight_every=0).mu_max

    def bad(mu):
        return any(_diverges(p, x, mu) for x in xs)

    lo = hi = bound
    while not bad(hi):
        lo, hi = hi, hi * 2.0
    while bad(lo):
        lo, hi = lo / 2.0, lo
    while hi / lo > 1.05:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if not bad(mid) else (lo, mid)
    ratio = bound / hi
    print(f"{name}: bound {bound:.4g}, onset {hi:.4g}, bound/onset {ratio:.3f}")
    assert 0.3 <= ratio <= 1.0, (bound, hi)
