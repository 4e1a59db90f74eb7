"""Inlined passes and set-up of the fused loop over the plant's blocks (numba ``inline="always"``).

* :func:`general_pass`: outputs and the exact one-sample state update for any J actuators, K sensors;
* :func:`window_gains`, :func:`held_inputs`, :func:`harmonic_tones`, :func:`harmonic`:
  set-up, and the reference harmonics' cos/sin shared with the tones';
* :func:`track_peaks`, :func:`guard_limits`: the causal divergence limits (records.LoopSettings.g_l1);
* :func:`padded_rows`: the rows the one-pass loops read, zero beyond the plant's blocks (the kernel pads
  to a multiple of :data:`PAD` blocks from 2 PAD blocks on);
* :func:`switched_plant`, :func:`map_state`, :func:`load_plant`: another plant taking over during the run
  (records.PlantSwitches), its arrays copied into the loop's own in place (no local changes type or identity);
* :func:`tones_grid`: the exact increments of continuous tones during a run-up (cubic Lagrange on the
  gain grid; the constant-speed pass stays in the kernel, where its rows are hoisted).

A trap of numba's ``inline="always"``: an array argument that the helper reads only in a branch, or a helper
with a loop in each of two branches, keeps its reference counting at every call (an atomic incref/decref
pair, which numba's pruning removes elsewhere). In the sample loop that cost 4 % (the reference noise m1 read
under ``if has_m1`` in a helper: one pair a sample) to 40 % (the tones' cos/sin, exact or rotated, as one
helper: six pairs), counted with gdb on NRT_incref; the kernel keeps those parts inline.
"""
from __future__ import annotations

import math

import numpy as np
from jit_cache import njit

from controllers.steps import INLINE

from avc.engine.records import LoopPlantArrays

PAD = 8   # blocks per vector-loop iteration (4 doubles a register x 2 interleaved) on AVX2


@njit(**INLINE)
def padded_rows(plant, nbp):
    """(18, nbp) C-contiguous rows, zero beyond the plant's nbk blocks: A's a11 a12 a21 a22; the
    first sensor's c (2 rows); actuator 0's x row and b (2 + 2); actuator 1's (actuator 0's if J = 1);
    the first tone's four gains (zeros without tones)."""
    nbk = plant.a.shape[1]
    j2 = 1 if plant.bu.shape[0] > 1 else 0
    out = np.zeros((18, nbp))
    for r in range(4):
        out[r, :nbk] = plant.a[r]
    for c in range(2):
        out[4 + c, :nbk] = plant.ce[0, c]
        out[6 + c, :nbk] = plant.cx[0, c]
        out[8 + c, :nbk] = plant.bu[0, c]
        out[10 + c, :nbk] = plant.cx[j2, c]
        out[12 + c, :nbk] = plant.bu[j2, c]
    if plant.tone.shape[0] > 0:
        for r in range(4):
            out[14 + r, :nbk] = plant.tone[0, r]
    return out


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
def tones_grid(s0, s1, tgrid, ng, nt, nbk, ug, tone_cos, tone_sin):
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
        cos_t = tone_cos[t]
        sin_t = tone_sin[t]
        for i in range(nbk):
            g_s0_re = wa * tgrid[r0, i] + wb * tgrid[r0 + 4, i] + wc * tgrid[r0 + 8, i] + wd * tgrid[r0 + 12, i]
            g_s0_im = wa * tgrid[r0 + 1, i] + wb * tgrid[r0 + 5, i] + wc * tgrid[r0 + 9, i] + wd * tgrid[r0 + 13, i]
            g_s1_re = wa * tgrid[r0 + 2, i] + wb * tgrid[r0 + 6, i] + wc * tgrid[r0 + 10, i] + wd * tgrid[r0 + 14, i]
            g_s1_im = wa * tgrid[r0 + 3, i] + wb * tgrid[r0 + 7, i] + wc * tgrid[r0 + 11, i] + wd * tgrid[r0 + 15, i]
            s0[i] += g_s0_re * cos_t - g_s0_im * sin_t
            s1[i] += g_s1_re * cos_t - g_s1_im * sin_t


@njit(**INLINE)
def window_gains(plant, kp):
    """(b1, kx, kb) per actuator j: b1 the one-sample displacement response of stack j to its own force
    (end-of-hold window), kx = 1 + kp_j dxu_jj, kb = 1 + kp_j b1_j."""
    J = plant.bu.shape[0]
    b1 = np.zeros(J)
    kx = np.ones(J)
    kb = np.ones(J)
    for j in range(J):
        acc = 0.0
        for i in range(plant.a.shape[1]):
            acc += plant.cx[j, 0, i] * plant.bu[j, 0, i] + plant.cx[j, 1, i] * plant.bu[j, 1, i]
        b1[j] = acc
        kx[j] = 1.0 + kp[j] * plant.dxu[j, j]
        kb[j] = 1.0 + kp[j] * acc
    return b1, kx, kb


@njit(**INLINE)
def held_inputs(plant):
    """Which disturbance inputs enter the state through b_d (held over the sample; tone inputs have none)."""
    nd = plant.bd.shape[0]
    held = np.zeros(nd, dtype=np.bool_)
    for dd in range(nd):
        for i in range(plant.a.shape[1]):
            if plant.bd[dd, 0, i] != 0.0 or plant.bd[dd, 1, i] != 0.0:
                held[dd] = True
    return held


@njit(**INLINE)
def harmonic_tones(tone_order, harm):
    """For each reference harmonic h, the first tone t of the same order (-1 if none): that tone's cos
    and sin, computed each sample from the same product order * phase, serve the reference too."""
    nh = harm.shape[0]
    out = np.full(nh, -1, dtype=np.int64)
    for h in range(nh):
        for t in range(tone_order.shape[0]):
            if out[h] < 0 and tone_order[t] == harm[h]:
                out[h] = t
    return out


@njit(**INLINE)
def harmonic(t, tone_cos, tone_sin, ph):
    """(cos, sin) of a reference harmonic's phase ph: tone t's of this sample when t >= 0 (the same
    numbers: the same product, the same functions), else computed."""
    if t >= 0:
        return tone_cos[t], tone_sin[t]
    return math.cos(ph), math.sin(ph)


@njit(**INLINE)
def track_peaks(d, n, pk):
    """pk[m] <- max(pk[m], |d[n, m]|); returns (any grew, every d[n, m] finite)."""
    grew = False
    finite = True
    for m in range(pk.shape[0]):
        a = abs(d[n, m])
        if not (a <= 1.7976931348623157e308):
            finite = False
        elif a > pk[m]:
            pk[m] = a
            grew = True
    return grew, finite


@njit(**INLINE)
def guard_limits(g_l1, pk, e0, e_scale, u0, u_scale):
    """(e_lim, u_lim) = (e0 + e_scale D, max(u0, u_scale D + 1e-300)), D = max(max_k sum_m g_l1[k, m]
    pk[m], 1e-30): the uncontrolled error cannot exceed D up to the sample whose peaks pk are (y(n)
    depends on d up to n only), so D bounds it causally."""
    D = 1e-30
    for k in range(g_l1.shape[0]):
        acc = 0.0
        for m in range(g_l1.shape[1]):
            acc += g_l1[k, m] * pk[m]
        if acc > D:
            D = acc
    return e0 + e_scale * D, max(u0, u_scale * D + 1e-300)


@njit(**INLINE)
def switched_plant(plant, sw, k):
    """Plant k of the switches ``sw`` (records.PlantSwitches) as LoopPlantArrays (the same numba type as ``plant``)."""
    return LoopPlantArrays(a=sw.a[k], bu=sw.bu[k], bd=sw.bd[k], ce=sw.ce[k], deu=sw.deu[k], ded=sw.ded[k],
                           cx=sw.cx[k], dxu=sw.dxu[k], dxd=sw.dxd[k], tone=sw.tone[k], tone_order=plant.tone_order,
                           tone_grid=plant.tone_grid, grid_u0=plant.grid_u0, grid_du=plant.grid_du)


@njit(**INLINE)
def map_state(s0, s1, transfer, nbk):
    """[s0; s1] <- transfer [s0; s1] over the first nbk blocks (transfer (2 nbk, 2 nbk))."""
    old = np.empty(2 * nbk)
    for i in range(nbk):
        old[i] = s0[i]
        old[nbk + i] = s1[i]
    for r in range(nbk):
        acc0 = 0.0
        acc1 = 0.0
        for c in range(2 * nbk):
            acc0 += transfer[r, c] * old[c]
            acc1 += transfer[nbk + r, c] * old[c]
        s0[r] = acc0
        s1[r] = acc1


@njit(**INLINE)
def load_plant(pk, nbp, kp, rows, a_now, tone_rows, ce, cx, bu, bd, deu, ded, dxu, dxd, b1, kx, kb, held):
    """Copy plant ``pk``'s arrays into the loop's own (in place); returns whether a disturbance input is held."""
    rows[:, :] = padded_rows(pk, nbp)
    a_now[:, :] = pk.a
    nt = pk.tone.shape[0]
    tone_rows[:, :] = pk.tone.reshape(nt * 4, pk.a.shape[1])
    ce[:, :, :] = pk.ce
    cx[:, :, :] = pk.cx
    bu[:, :, :] = pk.bu
    bd[:, :, :] = pk.bd
    deu[:, :] = pk.deu
    ded[:, :] = pk.ded
    dxu[:, :] = pk.dxu
    dxd[:, :] = pk.dxd
    nb1, nkx, nkb = window_gains(pk, kp)
    b1[:] = nb1
    kx[:] = nkx
    kb[:] = nkb
    held[:] = held_inputs(pk)
    return np.any(held)
