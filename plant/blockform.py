"""The real 2x2 block-diagonal (modal) form of a state space (A, B, C), for :mod:`plant.realize`.

A complex pair sigma +- j w with unit eigenvector vr + j vi becomes the block [[sigma, w], [-w, sigma]]
in the basis [vr, vi]; real eigenvalues are paired two by two into diagonal blocks, an odd one with a
padding state. A defective A (a Jordan block) has no such form and is refused. The states A couples
are decomposed apart (:func:`coupled_components`), so a modal model costs one small eigenproblem per
mode, not one of the whole A.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import matrix_balance

from plant.errors import PlantInputError

#: eigenvector-basis condition number above which a state matrix counts as defective
DEFECTIVE_COND = 1e10
#: relative reconstruction error of A from its eigen-decomposition above which A counts as defective
DEFECTIVE_RESIDUAL = 1e-8


def block_form(A, B, C, discrete=False):
    """Real 2x2 block-diagonal form of (A, B, C).

    Returns (blk (4, nb), bb (n_in, 2, nb), cc (n_out, 2, nb), kind (nb,) 0 complex pair / 1 two real
    eigenvalues / 2 one real eigenvalue and a padding state, lam (nb,) complex: the block's
    eigenvalue with positive imaginary part, or its first real one). Complex pairs come first, ordered
    by natural frequency (|lam|, or |log lam| when ``discrete``), then the real eigenvalues by value;
    the padding state, if any, is the last state.

    The states that A couples (the weakly connected components of its sparsity graph) are decomposed
    apart: a modal model (per mode [q, q'], in any state order) costs one 2x2 eigenproblem per mode
    instead of a dense eigen-decomposition, inverse and reconstruction of the whole A, cubic in the
    state count. A dense A is one component, decomposed as a whole."""
    n = A.shape[0]
    n_in, n_out = B.shape[1], C.shape[0]
    if n == 0:
        return np.zeros((4, 0)), np.zeros((n_in, 2, 0)), np.zeros((n_out, 2, 0)), np.zeros(0, int), np.zeros(0, complex)
    comps = coupled_components(A)
    sizes = np.array([len(c) for c in comps])
    parts = []
    for k in np.unique(sizes):   # the components of one size decomposed together (stacked LAPACK calls)
        idx = np.stack([comps[i] for i in np.nonzero(sizes == k)[0]])          # (g, k)
        parts.append(_component_modes(A[idx[:, :, None], idx[:, None, :]], B[idx], np.moveaxis(C[:, idx], 1, 0)))
    lam_c = np.concatenate([p[0] for p in parts])
    b_c = np.concatenate([p[1] for p in parts], axis=0)     # (m, 2, n_in): the rows of [vr, vi]
    c_c = np.concatenate([p[2] for p in parts], axis=0)     # (m, n_out, 2)
    lam_r = np.concatenate([p[3] for p in parts])
    b_r = np.concatenate([p[4] for p in parts], axis=0)     # (r, n_in)
    c_r = np.concatenate([p[5] for p in parts], axis=0)     # (r, n_out)
    wn = np.abs(np.log(lam_c)) if discrete else np.abs(lam_c)
    oc = np.lexsort((lam_c.imag, wn))
    orr = np.argsort(lam_r.real, kind="stable")
    lam_c, b_c, c_c = lam_c[oc], b_c[oc], c_c[oc]
    lam_r, b_r, c_r = lam_r[orr], b_r[orr], c_r[orr]
    m, r = lam_c.size, lam_r.size
    nb = m + (r + 1) // 2
    sig_, w_, lr = lam_c.real, lam_c.imag, lam_r.real
    lr_pad = np.concatenate([lr, [0.0]]) if r % 2 else lr
    blk = np.zeros((4, nb))
    blk[0, :m], blk[1, :m], blk[2, :m], blk[3, :m] = sig_, w_, -w_, sig_
    blk[0, m:], blk[3, m:] = lr_pad[0::2], lr_pad[1::2]
    kind = np.zeros(nb, dtype=int)
    kind[m:] = 1
    if r % 2:
        kind[-1] = 2
    lams = np.concatenate([lam_c, lam_r[0::2]])
    # state order: [vr_1, vi_1, ..., vr_m, vi_m, v_real_1, ..., v_real_r, padding]
    bs = np.zeros((2 * nb, n_in))
    bs[:2 * m] = b_c.reshape(2 * m, n_in)
    bs[2 * m:2 * m + r] = b_r
    cs = np.zeros((n_out, 2 * nb))
    cs[:, :2 * m] = c_c.transpose(1, 0, 2).reshape(n_out, 2 * m)
    cs[:, 2 * m:2 * m + r] = c_r.T
    bb = np.ascontiguousarray(bs.reshape(nb, 2, n_in).transpose(2, 1, 0))
    cc = np.ascontiguousarray(cs.reshape(n_out, nb, 2).transpose(0, 2, 1))
    return blk, bb, cc, kind, lams


def coupled_components(A) -> list:
    """The index sets of the states A couples: the weakly connected components of its nonzero pattern."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n_comp, label = connected_components(csr_matrix(A != 0), directed=True, connection="weak")
    if n_comp == 1:
        return [np.arange(A.shape[0])]
    order = np.argsort(label, kind="stable")
    return np.split(order, np.cumsum(np.bincount(label, minlength=n_comp))[:-1])


def _component_modes(A, B, C):
    """The modes of g coupled sets of k states each, every mode in the real basis of its eigenvector.

    ``A`` (g, k, k), ``B`` (g, k, n_in), ``C`` (g, n_out, k). Returns (lam_c (m,), b_c (m, 2, n_in),
    c_c (m, n_out, 2), lam_r (r,), b_r (r, n_in), c_r (r, n_out)): the complex eigenvalues with positive
    imaginary part, the input rows and output columns of their [vr, vi] basis (vr + j vi the unit
    eigenvector; the block [[sigma, w], [-w, sigma]]), then the same of the real eigenvalues. Each set
    is balanced first (diagonal scaling). Raises ValueError if a set's A is defective (see
    DEFECTIVE_COND and DEFECTIVE_RESIDUAL)."""
    g, k, _ = A.shape
    n_in, n_out = B.shape[2], C.shape[1]
    Ab = np.empty_like(A)
    scale = np.empty((g, k))
    for i in range(g):
        Ab[i], (scale[i], _) = matrix_balance(A[i], permute=False, separate=True)  # Ab = D^-1 A D
    lam, V = np.linalg.eig(Ab)
    lam, V = lam.astype(complex), V.astype(complex)
    is_c, is_r = lam.imag > 0, lam.imag == 0
    if np.any(2 * is_c.sum(axis=1) + is_r.sum(axis=1) != k):  # pragma: no cover - LAPACK returns exact pairs
        raise PlantInputError("sys: the eigenvalues of A do not come in conjugate pairs", parameter="sys")
    # per set, the columns of its basis: complex pairs first (vr, vi), then the real eigenvectors
    order = np.argsort(~is_c + 2 * ~(is_c | is_r), axis=1, kind="stable")   # complex, real, conjugates
    lam = np.take_along_axis(lam, order, axis=1)
    V = np.take_along_axis(V, order[:, None, :], axis=2)
    m = int(is_c.sum(axis=1)[0]) if g else 0
    if np.any(is_c.sum(axis=1) != m):     # sets of one size but with different numbers of complex pairs
        sets = [np.nonzero(is_c.sum(axis=1) == mm)[0] for mm in np.unique(is_c.sum(axis=1))]
        parts = [_component_modes(A[s], B[s], C[s]) for s in sets]
        return tuple(np.concatenate([p[q] for p in parts], axis=0) for q in range(6))
    Vc = V[:, :, :m] / np.linalg.norm(V[:, :, :m], axis=1, keepdims=True)
    Vr = V[:, :, m:k - m].real
    Tb = np.empty((g, k, k))
    Tb[:, :, 0:2 * m:2], Tb[:, :, 1:2 * m:2] = Vc.real, Vc.imag
    Tb[:, :, 2 * m:] = Vr
    sig_, w_, lr = lam[:, None, :m].real, lam[:, None, :m].imag, lam[:, None, m:k - m].real
    # Tb J (J the block-diagonal matrix of the blocks), column by column
    TJ = np.empty_like(Tb)
    TJ[:, :, 0:2 * m:2] = sig_ * Vc.real - w_ * Vc.imag
    TJ[:, :, 1:2 * m:2] = w_ * Vc.real + sig_ * Vc.imag
    TJ[:, :, 2 * m:] = Vr * lr
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # an ill-conditioned basis is reported below as defective
        try:
            Tinv = np.linalg.inv(Tb)
        except np.linalg.LinAlgError:
            Tinv = np.full_like(Tb, np.inf)
        cond = np.linalg.norm(Tb, 1, axis=(1, 2)) * np.linalg.norm(Tinv, 1, axis=(1, 2))
        resid = (np.linalg.norm(TJ @ Tinv - Ab, axis=(1, 2))
                 / np.maximum(np.linalg.norm(Ab, axis=(1, 2)), np.finfo(float).tiny))
    bad = ~(cond <= DEFECTIVE_COND) | ~(resid <= DEFECTIVE_RESIDUAL)
    if np.any(bad):
        i = int(np.nonzero(bad)[0][0])
        raise PlantInputError(
            "sys: the state matrix A is defective (a repeated eigenvalue without a full set of independent "
            f"eigenvectors, i.e. a Jordan block: eigenvector condition number {cond[i]:.3g} (limit "
            f"{DEFECTIVE_COND:.0e}), relative reconstruction error {resid[i]:.3g} (limit {DEFECTIVE_RESIDUAL:.0e})), "
            "so it has no modal form of real 2x2 blocks. A double integrator or other rigid-body mode: give it as "
            "modal data with Plant.from_modal (omega_rad_s = 0); otherwise realise the plant without the "
            "repeated (Jordan) pole.", parameter="sys")
    bs = Tinv @ (B / scale[:, :, None])           # (g, k, n_in)
    cs = (C * scale[:, None, :]) @ Tb             # (g, n_out, k)
    b_c = bs[:, :2 * m].reshape(g * m, 2, n_in)
    c_c = cs[:, :, :2 * m].reshape(g, n_out, m, 2).transpose(0, 2, 1, 3).reshape(g * m, n_out, 2)
    b_r = bs[:, 2 * m:].reshape(-1, n_in)
    c_r = cs[:, :, 2 * m:].transpose(0, 2, 1).reshape(-1, n_out)
    return (lam[:, :m].ravel(), b_c, c_c, lam[:, m:k - m].ravel(), b_r, c_r)
