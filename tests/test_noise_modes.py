"""The structured eigen-decomposition of the narrowband noise loop (avc.engine.noise.structured_modes)
against the dense one of the same loop matrix (numpy's LAPACK eig, an independent solver): the same
eigenvalues and the same line noise powers, on the rotor's concepts and on random modal plants; and
the dense solver takes over where the structure's own checks fail."""
from __future__ import annotations

import numpy as np
import pytest

from avc.engine.arrays import loop_arrays
from avc.engine.noise import dense_modes, line_noise_powers, noise_modes, structured_modes
from avc.engine.paths import notch_loop_matrix, secondary_path
from plant.loop import Plant

WINDOWS = (200, 4000, 40000)


def _hausdorff(a, b) -> float:
    d = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    return float(max(d.min(axis=0).max(), d.min(axis=1).max()))


def _powers(arr, om, s, mu, D, inject, modes):
    return np.array([line_noise_powers(arr, om, s, mu, D, WINDOWS, inject, h, modes=modes) for h in range(len(om))])


@pytest.fixture(scope="module")
def rotor_cases():
    from avc.engine.bounds import stability_bound
    from avc.engine.rotor import rotor_loop
    from avc.scenario import load_scenario
    from controllers.fxlms import FxLMSConfig

    scn = load_scenario()
    out = []
    for c in ("c1_torque", "c1_force", "c2", "c3", "c4"):
        for f in (150.0, 189.8, 500.0):
            rl = rotor_loop(scn, c, f, 0.1)
            arr = loop_arrays(rl.plant, rl.displacement_outputs)
            s = secondary_path(rl.plant, [f], 1)[:, 0, 0]
            mu = stability_bound(rl.plant, arr, FxLMSConfig(), f, 1, shat_gains=s).mu_default
            out.append((c, f, arr, np.array([2 * np.pi * f / scn.time.fs_hz]), s, mu))
    return out


def test_rotor_loops_take_the_structured_path_and_match_the_dense_solver(rotor_cases):
    """Every concept at 150 Hz, on the absorber's tuning mode (189.8 Hz) and at 500 Hz, at the default
    step: the structure solves each loop (no fallback), its eigenvalues are the dense ones within 1e-10
    and the line noise powers (three windows, both noise inputs) within 1e-9 relative."""
    for c, f, arr, om, s, mu in rotor_cases:
        for inject in ("sensor", "command"):
            st = structured_modes(arr, om, s, mu, 1, inject)
            assert st is not None, (c, f, inject)
            de = dense_modes(arr, om, s, mu, 1, inject)
            assert len(st[0]) == len(de[0])
            assert _hausdorff(st[0], de[0]) < 1e-10, (c, f)
            p_st, p_de = _powers(arr, om, s, mu, 1, inject, st), _powers(arr, om, s, mu, 1, inject, de)
            assert np.all(p_de > 0)
            np.testing.assert_allclose(p_st, p_de, rtol=1e-9, err_msg=f"{c} {f} {inject}")


def _random_loop(rng, FS=10_000.0):
    nm = int(rng.integers(1, 7))
    w = np.sort(rng.uniform(100, 3000, nm)) * 2 * np.pi
    p = Plant.from_modal(w, rng.uniform(0.002, 0.3, nm), rng.standard_normal((2, nm)),
                         rng.standard_normal((1, nm)), FS, output=("acc", "disp", "vel")[int(rng.integers(3))],
                         disturbance_inputs=(0,), actuator_inputs=(1,), error_outputs=(0,))
    arr = loop_arrays(p)
    nh, D = int(rng.integers(1, 3)), int(rng.integers(1, 4))
    f = rng.uniform(50, 2000) * np.arange(1, nh + 1)
    om = 2 * np.pi * f / FS
    s = secondary_path(p, f, D)[:, 0, 0]
    radius = lambda mu: np.max(np.abs(np.linalg.eigvals(notch_loop_matrix(arr, om, s, mu, D))))  # noqa: E731
    lo, hi = 0.0, 1.0
    while radius(hi) < 1.0:
        hi *= 10.0
    for _ in range(30):                     # the dense stability edge, by bisection
        lo, hi = ((lo + hi) / 2, hi) if radius((lo + hi) / 2) < 1.0 else (lo, (lo + hi) / 2)
    mu = lo * rng.uniform(0.05, 0.9)
    return arr, om, s, mu, D, radius(mu)


def test_random_modal_loops_match_the_dense_solver_or_fall_back_to_it():
    """60 random loops (1-6 modes, acceleration, displacement or velocity sensor, delay 1-3 samples,
    one or two harmonics, mu between 5 % and 90 % of the dense stability edge), away from the edge
    itself (radius < 1 - 1e-6, where the covariance 1/(1 - |lambda|^2) amplifies round-off in either
    solver): where the structure answers, its eigenvalues are the dense ones within 1e-9 and the
    noise powers within 1e-8 relative; where it does not, noise_modes is the dense answer, bit for
    bit. Most loops take the structured path."""
    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(60):
        arr, om, s, mu, D, radius = _random_loop(rng)
        if radius >= 1.0 - 1e-6:
            continue
        for inject in ("sensor", "command"):
            st = structured_modes(arr, om, s, mu, D, inject)
            de = dense_modes(arr, om, s, mu, D, inject)
            if st is None:
                lam, alpha = noise_modes(arr, om, s, mu, D, inject)
                assert np.array_equal(lam, de[0]) and np.array_equal(alpha, de[1])
                continue
            solved += 1
            assert _hausdorff(st[0], de[0]) < 1e-9
            np.testing.assert_allclose(_powers(arr, om, s, mu, D, inject, st), _powers(arr, om, s, mu, D, inject, de),
                                       rtol=1e-8)
    assert solved >= 60


def test_a_rigid_body_mode_goes_to_the_dense_solver():
    """A rigid-body mode is a defective block (A = [[1, T], [0, 1]]: one eigenvalue, one eigenvector):
    the structure declines it and noise_modes returns the dense decomposition unchanged."""
    FS = 10_000.0
    p = Plant.from_modal(np.array([0.0, 2 * np.pi * 800.0]), np.array([0.0, 0.05]), np.array([[1.0, 0.7], [0.4, 1.0]]),
                         np.array([[1.0, -0.5]]), FS, output="disp", disturbance_inputs=(0,), actuator_inputs=(1,),
                         error_outputs=(0,))
    arr = loop_arrays(p)
    assert arr.ce[0, 0, 0] != 0                # (a displacement sensor sees the rigid mode; acceleration would not)
    om = np.array([2 * np.pi * 300.0 / FS])
    s = secondary_path(p, [300.0], 1)[:, 0, 0]
    assert structured_modes(arr, om, s, 1e-3, 1, "sensor") is None
    lam, alpha = noise_modes(arr, om, s, 1e-3, 1, "sensor")
    de = dense_modes(arr, om, s, 1e-3, 1, "sensor")
    assert np.array_equal(lam, de[0]) and np.array_equal(alpha, de[1])


def test_two_blocks_with_one_pole_go_to_the_dense_solver():
    """Two modes with the same frequency and damping: a combination of them the loop cannot see has
    the shared pole as its eigenvalue, which the structure's closed-form eigenvectors cannot express;
    the structure declines the loop."""
    FS = 10_000.0
    w = 2 * np.pi * np.array([600.0, 600.0])
    p = Plant.from_modal(w, 0.02, np.array([[1.0, 0.3], [0.5, 1.0]]), np.array([[1.0, 0.8]]), FS, output="disp",
                         disturbance_inputs=(0,), actuator_inputs=(1,), error_outputs=(0,))
    arr = loop_arrays(p)
    om = np.array([2 * np.pi * 300.0 / FS])
    s = secondary_path(p, [300.0], 1)[:, 0, 0]
    assert structured_modes(arr, om, s, 1e-3, 1, "sensor") is None
