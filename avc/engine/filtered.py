"""The exact model's filtered reference: the secondary path's own modal recursion run on the reference.

The FIR form adapts on r_hat_kj = Shat_kj x. With the exact model Shat = S = z^{-D_c} H, H the plant's
ZOH modal state space from actuator j to error k, so r_hat is computed by stepping that state space
(the same 2x2 blocks, ZOH gains, outputs and feedthrough the loop steps) on the reference, delayed by
D_c: recursive, nothing truncated. The reference is known before the loop runs (its samples plus the
seeded reference noise), so the filtered reference is computed once, before the kernel, one sequence per
actuator-sensor pair; the kernel then reads it instead of filtering x through an FIR model.

Its plain-Python twin is :func:`avc.reference.modal_filter_reference`. Units: r_hat in the error unit
per actuator unit times the reference's unit.
"""
from __future__ import annotations

import numpy as np
from jit_cache import njit

from controllers.steps import JIT


@njit(**JIT)
def modal_filter(a, bu, ce, deu, x, delay):
    """(K, J, N): r[k, j, n] = (H_kj x)(n - delay), H_kj the modal state space (blocks ``a`` (4, nb),
    inputs ``bu`` (J, 2, nb), outputs ``ce`` (K, 2, nb), feedthrough ``deu`` (K, J)) started at rest."""
    J, K, nb, N = bu.shape[0], ce.shape[0], a.shape[1], x.shape[0]
    out = np.zeros((K, J, N))
    s0 = np.zeros(nb)
    s1 = np.zeros(nb)
    a11, a12, a21, a22 = a[0].copy(), a[1].copy(), a[2].copy(), a[3].copy()
    for j in range(J):
        s0[:] = 0.0
        s1[:] = 0.0
        b0, b1 = bu[j, 0].copy(), bu[j, 1].copy()
        if K == 1:     # one sensor: output and state update in one pass over the blocks (vectorises)
            c0, c1, dj = ce[0, 0].copy(), ce[0, 1].copy(), deu[0, j]
            for n in range(delay, N):
                f = x[n - delay]
                acc = dj * f
                for i in range(nb):
                    q0 = s0[i]
                    q1 = s1[i]
                    acc += c0[i] * q0 + c1[i] * q1
                    s0[i] = a11[i] * q0 + a12[i] * q1 + b0[i] * f
                    s1[i] = a21[i] * q0 + a22[i] * q1 + b1[i] * f
                out[0, j, n] = acc
            continue
        for n in range(delay, N):
            f = x[n - delay]
            for k in range(K):
                acc = deu[k, j] * f
                for i in range(nb):
                    acc += ce[k, 0, i] * s0[i] + ce[k, 1, i] * s1[i]
                out[k, j, n] = acc
            for i in range(nb):
                q0 = s0[i]
                q1 = s1[i]
                s0[i] = a11[i] * q0 + a12[i] * q1 + b0[i] * f
                s1[i] = a21[i] * q0 + a22[i] * q1 + b1[i] * f
    return out


def filtered_reference(arrays, x, delay_samples: int, gain: float = 1.0, extra_delay: int = 0) -> np.ndarray:
    """(K, J, N) r_hat_kj = gain z^{-(D_c + extra_delay)} H_kj x of the loop plant ``arrays``
    (:func:`avc.engine.arrays.loop_arrays`) on the reference ``x`` (N,): the exact model
    (``gain`` = 1, ``extra_delay`` = 0) or the perturbed model's gain error and extra delay."""
    x = np.ascontiguousarray(x, dtype=float)
    r = modal_filter(np.ascontiguousarray(arrays.a), np.ascontiguousarray(arrays.bu),
                     np.ascontiguousarray(arrays.ce), np.ascontiguousarray(arrays.deu), x,
                     int(delay_samples) + int(extra_delay))
    if gain != 1.0:
        r *= gain
    return r
