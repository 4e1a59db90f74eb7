"""Per-sample adaptive-filter steps: the single source of every update in avc.

The standalone kernels (``controllers/_kernels.py``) and the fused closed loop
(``avc/engine/kernel.py``) both call these; numba inlines them (``inline="always"``), so the fused
loop pays nothing for the indirection. The plain-Python twins of the kernels that call them live in
``avc/reference.py``.

Conventions (docs/fxlms.rst):

* the error is e = d + S u (the actuator *adds* to the disturbance at the sensor);
* every update is a steepest descent on e^2 with leakage:
  w <- (1 - mu beta) w - mu_eff e r_hat, r_hat the reference filtered by the model Shat;
* normalised: mu_eff = mu_bar / (eps + ||r_hat||^2), else mu_eff = mu;
* narrowband: two weights per harmonic, (a_h, b_h), on the references cos(h phi), sin(h phi);
  u = sum_h a_h cos(h phi) + b_h sin(h phi); with a complex model gain G = Shat(e^{j h w}) the
  filtered references are r_c = Re(G) cos - Im(G) sin, r_s = Im(G) cos + Re(G) sin (the response of
  Shat to the cos and sin references in steady state).

History buffers use the double-buffer layout of :func:`push`: a history of length L lives in an
array of length 2L, newest sample at ``pos`` and at ``pos + L``, so ``buf[pos:pos+L]`` is x(n),
x(n-1), ..., x(n-L+1) without wrapping.

Units: whatever the caller's signals carry; mu in 1/(e unit * r_hat unit) per sample.
"""
from __future__ import annotations

from jit_cache import njit

# Compiler flags, in one place. fastmath without 'nnan'/'ninf': divergence checks rely on NaN/inf
# comparisons behaving as IEEE says. 'reassoc' lets LLVM vectorise the dot products.
FASTMATH = {"nsz", "arcp", "contract", "reassoc"}
JIT = dict(cache=True, fastmath=FASTMATH, nogil=True)
INLINE = dict(inline="always", **JIT)


@njit(**INLINE)
def push(buf, pos, length, x):
    """Insert x as the newest sample of a double buffer; returns the new pos."""
    pos -= 1
    if pos < 0:
        pos = length - 1
    buf[pos] = x
    buf[pos + length] = x
    return pos


@njit(**INLINE)
def dot_buf(w, buf, pos, n):
    """sum_k w[k] buf[pos + k], k < n: an FIR output (w the taps, buf the input history)."""
    b = buf[pos:pos + n]     # a view: b[k] with k >= 0 needs no wraparound test (buf[pos + k] does)
    acc = 0.0
    for k in range(n):
        acc += w[k] * b[k]
    return acc


@njit(**INLINE)
def energy_buf(buf, pos, n):
    """sum_k buf[pos + k]^2, k < n: the normaliser ||r_hat||^2 of an FIR history."""
    b = buf[pos:pos + n]
    acc = 0.0
    for k in range(n):
        v = b[k]
        acc += v * v
    return acc


@njit(**INLINE)
def lms_update(w, buf, pos, n, leak, g):
    """The FIR (LMS/FxLMS/NLMS) update: w[k] <- leak w[k] - g buf[pos + k].

    For FxLMS g = mu_eff e and buf the filtered-reference history; leak = 1 - mu beta. For several
    error sensors call it once per sensor, with the leak on the first call only (1.0 after)."""
    b = buf[pos:pos + n]
    for k in range(n):
        w[k] = leak * w[k] - g * b[k]


@njit(**INLINE)
def step_size(mu, normalized, eps, energy):
    """mu_eff: mu, or mu / (eps + energy) for the normalised form."""
    if normalized:
        return mu / (eps + energy)
    return mu


@njit(**INLINE)
def nb_output(w, nh, c, s):
    """Narrowband command u = sum_h w[h] c[h] + w[nh + h] s[h] (weights: cos block, then sin block)."""
    u = 0.0
    for h in range(nh):
        u += w[h] * c[h] + w[nh + h] * s[h]
    return u


@njit(**INLINE)
def nb_filter(g_re, g_im, c, s):
    """Filtered references of one harmonic through a model gain G: (Re G c - Im G s, Im G c + Re G s)."""
    return g_re * c - g_im * s, g_im * c + g_re * s


@njit(**INLINE)
def nb_update(w, nh, rc, rs, leak, ge):
    """Narrowband update with one error sensor: w[h] <- leak w[h] - ge rc[h] (and the sin block).

    ge = mu_eff e. For several sensors use :func:`nb_update_acc` with the accumulated sums."""
    for h in range(nh):
        w[h] = leak * w[h] - ge * rc[h]
        w[nh + h] = leak * w[nh + h] - ge * rs[h]


@njit(**INLINE)
def nlms_update(sh, vbuf, pos, m, gain):
    """NLMS identification step of an FIR model: sh[k] <- sh[k] + gain vbuf[pos + k],
    gain = mu_id f / (eps + ||v||^2), f = y - sh . v the model's output error."""
    b = vbuf[pos:pos + m]
    for k in range(m):
        sh[k] = sh[k] + gain * b[k]
