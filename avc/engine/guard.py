"""The divergence guard's scale without a reference pass: the l1 norm of the plant's disturbance-to-error
impulse responses (from the 2x2 blocks' eigenvalues), which times the disturbance's peak so far bounds
the uncontrolled error (the kernel's causal guard, records.LoopSettings.g_l1). Used by
:mod:`avc.engine.loop` when the open-loop pass is deferred."""
from __future__ import annotations

import math

import numpy as np


def disturbance_l1(arrays) -> np.ndarray:
    """(K, nd): the l1 norm sum_n>=1 |h(n)| of each disturbance-to-error impulse response (the held
    disturbance, without the feedthrough), an upper bound per real 2x2 block from its eigenvalues:
    sum_n |c A^(n-1) b| <= sum_l |rho_l| / (1 - |lambda_l|), rho_l = (c v_l)(w_l b) the residues; for
    (nearly) equal eigenvalues, from A = m I + M (m = tr A / 2, M^2 a multiple of I),
    |c b|/(1 - r) + |c M b|/(1 - r)^2. A block with |lambda| >= 1 that the output sees and the input
    drives makes it inf (a rigid-body mode the sensor does not see, c b = c M b = 0, counts nothing)."""
    a11, a12, a21, a22 = arrays.a
    tr, det = a11 + a22, a11 * a22 - a12 * a21
    sq = np.sqrt((tr * tr - 4 * det).astype(complex))
    lam = np.stack([(tr + sq) / 2, (tr - sq) / 2])                       # (2, nb)
    r = np.abs(lam)
    b0, b1 = arrays.bd[:, 0], arrays.bd[:, 1]                            # (nd, nb)
    c0, c1 = arrays.ce[:, 0], arrays.ce[:, 1]                            # (K, nb)
    nb = arrays.a.shape[1]
    l1 = np.zeros((c0.shape[0], b0.shape[0], nb))
    if nb:
        close = np.abs(lam[0] - lam[1]) <= 1e-6 * np.maximum(r[0], 1e-300)
        with np.errstate(divide="ignore", invalid="ignore"):
            # right eigenvectors v_l = (a12, lam_l - a11) (or (lam_l - a22, a21)); rows w_l of V^-1
            use1 = np.abs(a12) >= np.abs(a21)
            v0 = np.where(use1, a12, lam - a22)
            v1 = np.where(use1, lam - a11, a21)
            det_v = v0[0] * v1[1] - v0[1] * v1[0]
            w00, w01, w10, w11 = v1[1] / det_v, -v0[1] / det_v, -v1[0] / det_v, v0[0] / det_v
            cv0 = c0[:, None, :] * v0[0] + c1[:, None, :] * v1[0]       # (K, 1, nb)
            cv1 = c0[:, None, :] * v0[1] + c1[:, None, :] * v1[1]
            wb0 = (w00 * b0 + w01 * b1)[None]                             # (1, nd, nb)
            wb1 = (w10 * b0 + w11 * b1)[None]
            eig = np.abs(cv0 * wb0) / (1 - r[0]) + np.abs(cv1 * wb1) / (1 - r[1])
            rr = np.maximum(r[0], r[1])
            m = tr / 2
            # A = m I + M with M^2 = (disc/4) I: A^k = s_k I + t_k M, |s_k| <= r^k, |t_k| <= k r^(k-1)
            mb0, mb1 = (a11 - m) * b0 + a12 * b1, a21 * b0 + (a22 - m) * b1
            cb = np.abs(c0[:, None, :] * b0[None] + c1[:, None, :] * b1[None])      # (K, nd, nb)
            cmb = np.abs(c0[:, None, :] * mb0[None] + c1[:, None, :] * mb1[None])
            jordan = cb / (1 - rr) + cmb / (1 - rr) ** 2
        l1 = np.where(close[None, None] | ~np.isfinite(eig), jordan, eig)
        unseen = (cb == 0) & (cmb == 0)          # then c A^k b = 0 for every k
        l1 = np.where(unseen, 0.0, np.where((rr < 1)[None, None] & np.isfinite(l1), l1, math.inf))
    return l1.sum(axis=2)
