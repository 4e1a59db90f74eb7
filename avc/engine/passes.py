"""Inlined passes of the fused loop over the plant's blocks (numba ``inline="always"``: no call cost).

* :func:`general_pass`: outputs and the exact one-sample state update for any J actuators, K sensors;
* :func:`tones_grid`: the exact increments of continuous tones during a run-up (cubic Lagrange on the
  gain grid; the constant-speed pass stays in the kernel, where its rows are hoisted).
"""
from __future__ import annotations

import math

from numba import njit

from controllers.steps import INLINE


@njit(**INLINE)
def general_pass(s0, s1, y, xr, f, a11, a12, a21, a22, ce, cx, bu, K, J, nbk):
    """y_k += c_k . s, x_j += cx_j . s (one pass per row), then s <- A s + sum_j b_j f_j."""
    for k in range(K):
        r0 = ce[k, 0]
        r1 = ce[k, 1]
        acc = y[k]
        for i in range(nbk):
            acc += r0[i] * s0[i] + r1[i] * s1[i]
        y[k] = acc
    for j in range(J):
        r0 = cx[j, 0]
        r1 = cx[j, 1]
        acc = xr[j]
        for i in range(nbk):
            acc += r0[i] * s0[i] + r1[i] * s1[i]
        xr[j] = acc
    b0 = bu[0, 0]
    b1 = bu[0, 1]
    f0 = f[0]
    for i in range(nbk):
        q0 = s0[i]
        q1 = s1[i]
        s0[i] = a11[i] * q0 + a12[i] * q1 + b0[i] * f0
        s1[i] = a21[i] * q0 + a22[i] * q1 + b1[i] * f0
    for j in range(1, J):
        r0 = bu[j, 0]
        r1 = bu[j, 1]
        fj = f[j]
        for i in range(nbk):
            s0[i] += r0[i] * fj
            s1[i] += r1[i] * fj


@njit(**INLINE)
def tones_grid(s0, s1, tgrid, ng, nt, nbk, ug, tc, ts):
    """The same with the gains at grid position ``ug`` (node k at u = k) by cubic Lagrange on the four
    nodes k0 .. k0 + 3 around it (k0 = floor(u) - 1, clipped to the grid)."""
    k0 = int(math.floor(ug)) - 1
    if k0 < 0:
        k0 = 0
    elif k0 > ng - 4:
        k0 = ng - 4
    xg = ug - (k0 + 1)
    wa = -xg * (xg - 1.0) * (xg - 2.0) / 6.0
    wb = (xg + 1.0) * (xg - 1.0) * (xg - 2.0) / 2.0
    wc = -(xg + 1.0) * xg * (xg - 2.0) / 2.0
    wd = (xg + 1.0) * xg * (xg - 1.0) / 6.0
    for t in range(nt):
        r0 = 4 * (t * ng + k0)
        ct = tc[t]
        st_ = ts[t]
        for i in range(nbk):
            gqr = wa * tgrid[r0, i] + wb * tgrid[r0 + 4, i] + wc * tgrid[r0 + 8, i] + wd * tgrid[r0 + 12, i]
            gqi = wa * tgrid[r0 + 1, i] + wb * tgrid[r0 + 5, i] + wc * tgrid[r0 + 9, i] + wd * tgrid[r0 + 13, i]
            gdr = wa * tgrid[r0 + 2, i] + wb * tgrid[r0 + 6, i] + wc * tgrid[r0 + 10, i] + wd * tgrid[r0 + 14, i]
            gdi = wa * tgrid[r0 + 3, i] + wb * tgrid[r0 + 7, i] + wc * tgrid[r0 + 11, i] + wd * tgrid[r0 + 15, i]
            s0[i] += gqr * ct - gqi * st_
            s1[i] += gdr * ct - gdi * st_
