"""Multiple-scales slow flow of the absorber (absorber.md (c)): Table 3, Fig. 3, Fig. 6, bandwidth."""
import math

import numpy as np
import pytest

from plant import absorber as A

P0 = A.AbsorberParams()

# Table 3 of the paper: Δa1 (x 1e-5) against σ
TABLE3 = {-0.4: 3.254, -0.35: 3.754, -0.3: 4.345, -0.25: 5.036, -0.2: 5.842, -0.15: 6.749,
          -0.1: 7.773, -0.05: 8.865, 0.0: 10.0, 0.05: 8.860, 0.1: 7.772, 0.15: 6.756,
          0.2: 5.841, 0.25: 5.037, 0.3: 4.343, 0.35: 3.754}


def test_delta_a1_closed_form_matches_numeric_slow_flow():
    sig = np.array(sorted(TABLE3))
    closed = A.delta_a1_closed(P0, sig)
    numeric = A.delta_a1_numeric(P0, sig, T1_end=2000.0, n_out=40001)
    # sampling of the trajectory on 40001 points over 2000 slow-time units: < 1e-4 relative
    assert np.max(np.abs(numeric - closed) / closed) < 1e-4
    # and the ODE integration of the complex slow flow gives the same trajectory
    T, a1, a2 = A.slowflow_integrate(P0, 200.0, sigma=-0.2, n_out=2001)
    a1c, a2c = A.slowflow_closed(P0, T, sigma=-0.2)
    assert np.max(np.abs(a1 - a1c)) < 1e-8 * P0.a10
    assert np.max(np.abs(a2 - a2c)) < 1e-8 * P0.a10 / math.sqrt(A.modal_constants(P0)["v"])


def test_table3_against_paper():
    """Closed form (κ = 0.21883 from Table 1 with k0 = 6.89e4 N/mm) vs the printed Table 3.

    Tolerance: 0.01 (x 1e-5) absolute, i.e. < 0.15 % of each entry. Rows that do not agree to the
    printed digits within 1.5 units of the last place (|diff| > 0.0015): −0.25, −0.2, −0.15, +0.05,
    +0.15, +0.2, +0.25, +0.3 (worst −0.15: 6.758 vs 6.749). The paper
    is asymmetric in σ (8.865 vs 8.860 at ±0.05), the physics is symmetric: the closed form is
    asserted, the paper is within 0.01."""
    sig = np.array(sorted(TABLE3))
    ours = A.delta_a1_closed(P0, sig) * 1e5
    paper = np.array([TABLE3[s] for s in sig])
    assert np.max(np.abs(ours - paper)) < 0.01
    off = sorted(float(s) for s, o, q in zip(sig, ours, paper) if abs(o - q) > 0.0015)
    assert off == [-0.25, -0.2, -0.15, 0.05, 0.15, 0.2, 0.25, 0.3]
    # σ = 0 is complete exchange; σ = −0.4 is 3.254 exactly as printed
    assert ours[sig == 0.0][0] == pytest.approx(10.0, abs=1e-12)
    assert ours[0] == pytest.approx(3.254, abs=5e-4)


def test_slow_flow_symmetric_in_sigma_and_independent_of_a10():
    sig = np.linspace(0.05, 0.4, 8)
    for model in ("paper", "eq2"):
        plus = A.delta_a1_numeric(P0, sig, model=model, T1_end=500.0, n_out=20001)
        minus = A.delta_a1_numeric(P0, -sig, model=model, T1_end=500.0, n_out=20001)
        assert np.max(np.abs(plus - minus)) < 1e-12 * P0.a10
        big = A.delta_a1_numeric(P0, sig, model=model, T1_end=500.0, n_out=20001, a10=7e-3)
        assert np.max(np.abs(big / 7e-3 - plus / P0.a10)) < 1e-12


def test_undamped_energy_integral_conserved():
    """a1^2 + v a2^2 = E (Eqs. 48-49), with the polar Eqs. (41), (42), (46) integrated numerically."""
    for model in ("paper", "eq2"):
        for sigma in (0.0, 0.2):
            P, Q = A.slowflow_pq(P0, model, sigma)
            v = P / Q
            T, a1, a2 = A.slowflow_integrate(P0, 100.0, sigma=sigma, model=model, form="polar", rtol=1e-12)
            E = a1 ** 2 + v * a2 ** 2
            assert np.max(np.abs(E - E[0])) < 1e-8 * E[0]
            # full exchange at σ = 0: a2_max = a10/sqrt(v)
            if sigma == 0.0:
                assert a2.max() == pytest.approx(P0.a10 / math.sqrt(v), rel=1e-4)
                assert a1.min() < 1e-3 * P0.a10


def test_polar_and_complex_forms_agree():
    T, a1p, a2p = A.slowflow_integrate(P0, 50.0, sigma=0.1, xi1=5e-4, xi2=0.007, form="polar", rtol=1e-12)
    a1c, a2c = A.slowflow_closed(P0, T, sigma=0.1, xi1=5e-4, xi2=0.007)
    assert np.max(np.abs(a1p - a1c)) < 1e-6 * P0.a10


def test_bandwidth_both_criteria():
    bw = A.bandwidth(P0)
    k = bw["kappa"]
    s1 = bw["half_max"]["sigma2"]
    s2 = bw["max_over_sqrt2"]["sigma2"]
    d = A.delta_a1_closed(P0, [s1, s2])
    assert d[0] == pytest.approx(P0.a10 / 2, rel=1e-12)
    assert d[1] == pytest.approx(P0.a10 / math.sqrt(2), rel=1e-12)
    assert s1 == pytest.approx(0.2527, abs=1e-4)
    assert s2 == pytest.approx(0.1341, abs=1e-4)
    assert bw["half_max"]["sigma1"] == -s1
    # the paper's "(−1.4, 1.4)" is not what its own Table 3 gives: Δa1(1.4) is far below max/2
    assert A.delta_a1_closed(P0, 1.4) < 0.1 * P0.a10
    # from the sampled table (0.05 steps) by interpolation: within the sampling error of the edges
    sig = np.round(np.arange(-0.4, 0.3501, 0.05), 10)
    fs = A.bandwidth_from_samples(sig, A.delta_a1_closed(P0, sig))
    assert fs["half_max"]["sigma2"] == pytest.approx(s1, abs=5e-3)
    assert fs["max_over_sqrt2"]["sigma1"] == pytest.approx(-s2, abs=5e-3)
    assert 2 * k / math.sqrt(3) == pytest.approx(s1, rel=1e-14)


def test_decay_rate_and_optimal_xi2():
    k = A.modal_constants(P0)["kappa"]
    xi1 = P0.xi1_slow
    # below critical coupling the slow eigenvalues are complex: rate = (ξ1 + ξ2)/2
    xs = np.array([0.001, 0.003, 0.005, 0.007])
    r = A.decay_rate(P0, xs, reading="printed")
    assert np.allclose(r, (xi1 + xs) / 2, rtol=1e-10)
    rs = A.decay_rate(P0, xs, reading="scaled")
    assert np.allclose(rs, (xi1 + xs) / (2 * P0.epsilon), rtol=1e-10)
    # Fig. 6 trend: faster decay as ξ2 rises 0.001 -> 0.007, both readings
    assert np.all(np.diff(r) > 0) and np.all(np.diff(rs) > 0)
    for reading, f in (("printed", 1.0), ("scaled", 1 / P0.epsilon)):
        o = A.optimal_xi2(P0, reading=reading)
        assert o["xi2_closed"] == pytest.approx((xi1 * f + 2 * k) / f, rel=1e-12)
        assert o["xi2_numeric"] == pytest.approx(o["xi2_closed"], rel=1e-6)
        # past the optimum the decay slows again (over-damped absorber decouples)
        big = A.decay_rate(P0, [o["xi2_closed"], 3 * o["xi2_closed"]], reading=reading)
        assert big[1] < big[0]
    # reading (ii) in physical ξ2: optimum ≈ 0.00925, above the paper's "best" 0.007
    assert A.optimal_xi2(P0, reading="scaled")["xi2_closed"] == pytest.approx(0.00925, abs=1e-5)


def test_damped_slow_flow_decays_at_predicted_rate():
    T = np.linspace(0.0, 400.0, 4001)
    a1, a2 = A.slowflow_closed(P0, T, 0.0, 0.025, 0.35)
    E = a1 ** 2 + A.modal_constants(P0)["v"] * a2 ** 2
    rate = A.decay_rate(P0, [0.007], reading="scaled")[0]
    fit = -np.polyfit(T[2000:], np.log(E[2000:]), 1)[0] / 2
    assert fit == pytest.approx(rate, rel=0.02)
