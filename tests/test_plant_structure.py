"""Plant.from_statespace on a modal model: the decoupled states are decomposed apart (one small
eigenproblem per mode, not one dense one of the whole A), with the same plant as the dense path.

References: the dense path (the eigen-decomposition of the whole A, as every plant was built before)
and an independent dense ZOH model (the expm of the full [[A, B], [0, 0]] T and C (zI - Ad)^-1 Bd + D).
Error measure: max |H - H_ref| over the grid / the entry's peak |H_ref| (as in test_plant_loop).
"""
import control
import numpy as np
import pytest
from scipy.linalg import expm

from plant import blockform
from plant.loop import Plant

FS = 20_000.0
F = np.linspace(5.0, 9_000.0, 301)


def modal_statespace(n_modes, n_in=2, n_out=3, seed=0, shuffle=True, extra_dense=0):
    """x = [q; q'] of n_modes modes (q'' + 2 z w q' + w^2 q = phi_in u, y = phi_out q), its states in a
    random order; with ``extra_dense`` > 0 a dense coupled block of that size (two real poles among its
    eigenvalues are likely) is appended."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.sort(rng.uniform(30.0, 8_000.0, n_modes))
    z = rng.uniform(0.005, 0.05, n_modes)
    m = n_modes
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-np.diag(w ** 2), -np.diag(2 * z * w)]])
    B = np.vstack([np.zeros((m, n_in)), rng.standard_normal((m, n_in))])
    C = np.hstack([rng.standard_normal((n_out, m)), np.zeros((n_out, m))])
    if extra_dense:
        k = extra_dense
        Ad = -2000.0 * np.eye(k) + 800.0 * rng.standard_normal((k, k))
        A = np.block([[A, np.zeros((2 * m, k))], [np.zeros((k, 2 * m)), Ad]])
        B = np.vstack([B, rng.standard_normal((k, n_in))])
        C = np.hstack([C, rng.standard_normal((n_out, k))])
    if shuffle:
        p = rng.permutation(A.shape[0])
        A, B, C = A[np.ix_(p, p)], B[p], C[:, p]
    return A, B, C, np.zeros((n_out, n_in))


def dense_zoh_response(A, B, C, D, f_hz, fs=FS):
    """C (zI - Ad)^-1 Bd + D, Ad and Bd from the expm of the whole augmented matrix (no block form)."""
    n, nin = B.shape
    aug = np.zeros((n + nin, n + nin))
    aug[:n, :n], aug[:n, n:] = A, B
    e = expm(aug / fs)
    Ad, Bd = e[:n, :n], e[:n, n:]
    z = np.exp(2j * np.pi * np.asarray(f_hz) / fs)
    return np.array([C @ np.linalg.solve(zk * np.eye(n) - Ad, Bd) + D for zk in z])


def rel_err(h, ref):
    return float((np.abs(h - ref) / np.abs(ref).max(axis=0, keepdims=True)).max())


def dense_block_form(A, B, C, discrete=False):
    """The dense path: the whole A decomposed as one coupled set (what the realisation did for every A)."""
    real_components = blockform.coupled_components
    try:
        blockform.coupled_components = lambda a: [np.arange(a.shape[0])]
        return blockform.block_form(A, B, C, discrete)
    finally:
        blockform.coupled_components = real_components


def test_a_modal_model_splits_into_one_component_per_mode():
    A, B, C, D = modal_statespace(40)
    comps = blockform.coupled_components(A)
    assert len(comps) == 40 and sorted(len(c) for c in comps) == [2] * 40
    assert sorted(np.concatenate(comps).tolist()) == list(range(80))
    # a dense A is one component
    rng = np.random.default_rng(3)
    assert len(blockform.coupled_components(rng.standard_normal((7, 7)))) == 1


@pytest.mark.parametrize("extra_dense", [0, 5])
def test_split_realisation_equals_the_dense_path_and_a_dense_zoh_model(extra_dense):
    A, B, C, D = modal_statespace(25, extra_dense=extra_dense, seed=extra_dense)
    sys = control.ss(A, B, C, D)
    p = Plant.from_statespace(sys, fs_hz=FS, disturbance_inputs=[0], actuator_inputs=[1])
    # the same eigenvalues (blocks) as the dense path, in the same order
    blk, bb, cc, kind, lam = blockform.block_form(A, B, C)
    blk0, bb0, cc0, kind0, lam0 = dense_block_form(A, B, C)
    assert np.array_equal(kind, kind0)
    assert np.max(np.abs(lam - lam0) / np.abs(lam0)) < 1e-12
    assert np.max(np.abs(blk - blk0)) <= 1e-12 * np.max(np.abs(blk0))
    # each block's input-output product (basis-free: the block's transfer function) agrees
    for o in range(cc.shape[0]):
        for k in range(bb.shape[0]):
            g = (cc[o, 0] - 1j * cc[o, 1]) * (bb[k, 0] + 1j * bb[k, 1])
            g0 = (cc0[o, 0] - 1j * cc0[o, 1]) * (bb0[k, 0] + 1j * bb0[k, 1])
            assert np.max(np.abs(g - g0)) <= 1e-9 * np.max(np.abs(g0))
    # the ZOH response against the dense model, and the continuous one against python-control
    assert rel_err(p.frequency_response(F), dense_zoh_response(A, B, C, D, F)) < 1e-8
    h_ct = np.asarray(control.frequency_response(sys, 2 * np.pi * F, squeeze=False).complex).transpose(2, 0, 1)
    assert rel_err(p.tone_response(F), h_ct) < 1e-9


def test_a_dense_matrix_is_one_set_and_matches_the_dense_zoh_model():
    rng = np.random.default_rng(5)
    A = -3000.0 * np.eye(9) + 2000.0 * rng.standard_normal((9, 9))
    B, C, D = rng.standard_normal((9, 2)), rng.standard_normal((3, 9)), np.zeros((3, 2))
    p = Plant.from_statespace(control.ss(A, B, C, D), fs_hz=FS)
    assert rel_err(p.frequency_response(F), dense_zoh_response(A, B, C, D, F)) < 1e-8
    assert len(blockform.coupled_components(A)) == 1


def test_a_defective_component_is_still_refused():
    A, B, C, D = modal_statespace(3, shuffle=False)
    A = np.block([[A, np.zeros((6, 2))], [np.zeros((2, 6)), np.array([[-5.0, 1.0], [0.0, -5.0]])]])
    B, C = np.vstack([B, np.ones((2, 2))]), np.hstack([C, np.ones((3, 2))])
    with pytest.raises(ValueError, match="defective"):
        Plant.from_statespace(control.ss(A, B, C, np.zeros((3, 2))), fs_hz=FS)


def test_discrete_modal_model_splits_too():
    A, B, C, D = modal_statespace(12)
    sysd = control.c2d(control.ss(A, B, C, D), 1.0 / FS, "zoh")
    blk, bb, cc, kind, lam = blockform.block_form(np.asarray(sysd.A), np.asarray(sysd.B), np.asarray(sysd.C), True)
    blk0, *_ , lam0 = dense_block_form(np.asarray(sysd.A), np.asarray(sysd.B), np.asarray(sysd.C), True)
    assert np.max(np.abs(lam - lam0)) < 1e-12
    p = Plant.from_statespace(sysd)
    ref = np.asarray(control.frequency_response(sysd, 2 * np.pi * F, squeeze=False).complex).transpose(2, 0, 1)
    assert rel_err(p.frequency_response(F), ref) < 1e-8
