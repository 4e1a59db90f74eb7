"""The absorber on the FE rotor must show its coupling: a free vibration of the gear-pair torsion mode
with the absorber tuned to it, against the 1:1 internal-resonance slow flow (absorber.md (c)).

The steady checks of test_absorber_rotor.py (absorber tuned far above the mesh lines: < 0.01 dB against
the locked absorber) pass with the Coriolis/centrifugal coupling removed; this one does not.

Physics (absorber.md (c), transcribed to one rotor mode): spin Omega_g, target mode q_t (mass-normalised,
gear-rotation participation phi_g), absorber x tuned to it (k = m w_t^2). Linearised about steady spin,
the Coriolis torque -2 m r Omega_g x' drives q_t and the centrifugal term 2 m r Omega_g theta_g' drives x.
Averaging (q_t = Re A1 e^{j w_t t}, x = Re A2 e^{j w_t t}) gives the linear slow flow

    d/dt [A1, A2] = [[-xi_1, -kappa], [kappa, -xi_2 + j sigma]] [A1, A2]   (up to a scaling of A2)

    kappa = Omega_g r phi_g sqrt(m)        (absorber.md: kappa_phys = Omega sqrt(m r^2 / Ig*))
    sigma = sqrt(w_t^2 - Omega_g^2) - w_t  (the centrifugal softening k - m Omega_g^2 detunes the absorber)
    xi_1 = zeta_t w_t (rotor modal damping), xi_2 = c / (2 m) (absorber damping)

so from A1(0) = a10, A2(0) = 0 the rotor-mode envelope is |expm(S t)[0, 0]| a10: undamped it beats,
|A1| = a10 sqrt(1 - 4 kappa^2/(sigma^2 + 4 kappa^2) sin^2(sqrt(sigma^2 + 4 kappa^2) t / 2)), first minimum
a10 |sigma|/sqrt(sigma^2 + 4 kappa^2) at t = pi/sqrt(sigma^2 + 4 kappa^2); with the absorber's damping the
rotor mode, undamped by itself, loses its energy through the absorber at ~xi_2/2. Locked, the envelope
stays a10.
"""
import numpy as np
import pytest
from scipy.linalg import expm

from plant import _absorber_rotor_kernels as kern
from plant.absorber_rotor import build_rotor_absorber
from plant.rotor import RotorParams

MESH_HZ, TEETH = 300.0, 27          # gear spin 2 pi 300/27 = 69.8 rad/s
DT, T_END = 2e-3, 0.3               # envelope sampled every 2 ms over two beats


@pytest.fixture(scope="module")
def ra():
    return build_rotor_absorber(RotorParams(), 0.02, 0.03, 0.007, "torsion")


def _free_vibration(ra, locked, absorber_damped, rotor_damped):
    """Target mode released from q_t = a10 at rest (spin on, every other mode at rest, no TE); the
    envelope sqrt(q_t^2 + (q_t'/w_t)^2)/a10 of the modal coordinate every DT (kernel run in chunks)."""
    w = ra.modes.omega_rad_s[ra.keep]
    n = len(w)
    kt = int(np.flatnonzero(ra.keep == ra.target_index)[0])
    spin = int(np.flatnonzero(w == 0.0)[0])
    om_g = 2 * np.pi * MESH_HZ / TEETH
    m, r, k = ra.mass_kg, ra.radius_m, ra.k_n_per_m
    tzw = 2 * ra.modes.zeta[ra.keep] * w if rotor_damped else np.zeros(n)
    c_a = ra.c_n_s_per_m if absorber_damped else 0.0
    a10 = 1e-4
    q, qd = np.zeros(n), np.zeros(n)
    q[kt] = a10
    qd[spin] = om_g / ra.phi_g[spin]
    x, xd = (0.0 if locked else m * r * om_g ** 2 / (k - m * om_g ** 2)), 0.0   # centrifugal offset
    steps = int(np.ceil(DT / (0.25 / w.max())))
    h = DT / steps
    env = [1.0]
    for _ in range(int(round(T_END / DT))):
        out = kern.rk4_rotor_absorber(q, qd, x, xd, w ** 2, tzw, ra.b_te, ra.phi_g, ra.phi_h, np.zeros(1),
                                      np.zeros(1), 0.0, 0, m, r, k, c_a, locked, h, steps, steps)
        q, qd, x, xd = out.q, out.qd, out.x, out.xd
        env.append(np.hypot(q[kt], qd[kt] / w[kt]) / a10)
    t = DT * np.arange(len(env))
    # the slow-flow prediction
    wt = w[kt]
    kappa = om_g * r * ra.phi_g[kt] * np.sqrt(m)
    sigma = np.sqrt(wt ** 2 - om_g ** 2) - wt
    xi1 = ra.modes.zeta[ra.target_index] * wt if rotor_damped else 0.0
    xi2 = c_a / (2 * m)
    S = np.array([[-xi1, -kappa], [kappa, -xi2 + 1j * sigma]])
    pred = np.array([abs(expm(S * tt)[0, 0]) for tt in t])
    return t, np.array(env), pred, kappa, sigma, xi2


def test_locked_absorber_leaves_the_free_vibration_alone(ra):
    t, env, _, _, _, _ = _free_vibration(ra, locked=True, absorber_damped=True, rotor_damped=False)
    assert np.max(np.abs(env - 1.0)) < 1e-6


@pytest.mark.parametrize("absorber_damped", [False, True])
def test_free_vibration_follows_the_internal_resonance_slow_flow(ra, absorber_damped):
    """Rotor modal damping off (so only the absorber can change the envelope). The envelope follows the
    slow flow within 0.03 (of a10) at every 2 ms sample (first-order averaging: errors O(kappa/w_t) =
    1 %, plus the off-resonant coupling to the other modes; measured 0.014 undamped, 0.012 damped).
    Undamped: the first minimum sits at pi/sqrt(sigma^2 + 4 kappa^2) = 0.138 s (kappa = 11.3 rad/s,
    sigma = -2.0 rad/s) within 6 ms (3 samples; measured 0.136 s) and reaches |sigma|/sqrt(sigma^2 +
    4 kappa^2) = 0.09 a10 within 0.03 (measured 0.079): nearly all the energy is in the absorber; by
    t = 2 x 0.138 s it is back (> 0.9). Damped (xi_2 = 8.35 /s): at 0.3 s the envelope is 0.296 (slow
    flow 0.296), far below the locked 1.0: the absorber drains the mode."""
    t, env, pred, kappa, sigma, xi2 = _free_vibration(ra, locked=False, absorber_damped=absorber_damped,
                                                      rotor_damped=False)
    assert kappa == pytest.approx(11.33, rel=1e-3) and sigma == pytest.approx(-2.046, rel=1e-3)
    assert np.max(np.abs(env - pred)) < 0.03
    if not absorber_damped:
        rate = np.sqrt(sigma ** 2 + 4 * kappa ** 2)
        first = t < 0.2
        t_min = t[first][np.argmin(env[first])]
        assert abs(t_min - np.pi / rate) < 3 * DT
        assert abs(env[first].min() - abs(sigma) / rate) < 0.03
        assert env[np.argmin(np.abs(t - 2 * np.pi / rate))] > 0.9
    else:
        assert env[-1] < 0.35 and abs(env[-1] - pred[-1]) < 0.03


def test_rotor_damped_free_decay_has_the_absorbers_slow_tail(ra):
    """With the rotor's own damping (zeta = 0.05: xi_1 = 59.6 /s > kappa) the slow flow is overdamped:
    part of the mode's energy parks in the lightly damped absorber and leaks back, so the rotor mode
    decays with a slow tail instead of e^{-xi_1 t}. Slow flow: 0.0156 a10 at 0.1 s and 0.0108 a10 at
    0.15 s, against the locked 0.0025 and 0.00013; the simulation follows it within 5 % (|ln ratio| <
    0.05; measured <= 0.02) at 0.05, 0.1 and 0.15 s and lies > 10x above the locked decay at 0.15 s
    (measured 85x). Locked: e^{-xi_1 t} within 0.05 in ln (the envelope measure sqrt(q^2 + (q'/w)^2)
    of a damped mode ripples by O(zeta); measured 0.02)."""
    _, env_l, _, _, _, _ = _free_vibration(ra, locked=True, absorber_damped=True, rotor_damped=True)
    t, env, pred, _, _, _ = _free_vibration(ra, locked=False, absorber_damped=True, rotor_damped=True)
    xi1 = ra.modes.zeta[ra.target_index] * ra.modes.omega_rad_s[ra.target_index]
    for tc in (0.05, 0.1, 0.15):
        i = int(np.argmin(np.abs(t - tc)))
        assert abs(np.log(env_l[i]) + xi1 * t[i]) < 0.05            # locked: the plain modal decay
        assert abs(np.log(env[i] / pred[i])) < 0.05
    i = int(np.argmin(np.abs(t - 0.15)))
    assert env[i] > 10 * env_l[i]
