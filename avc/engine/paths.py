"""Path responses of a loop plant (:class:`plant.loop.Plant`), as the controller sees them.

* secondary path S_kj(e^{jwT}) = e^{-j w T D_c} H_kj(e^{jwT}): actuator command j (held) -> error k,
  with the computational delay D_c; [error unit per actuator unit];
* primary path: disturbance tone -> error (the exact continuous-tone response);
* impulse responses of S (FIR models);
* the dense state matrix of the narrowband loop (plant + delay + two-weight notch), the reference of
  the fast crossing bound in :mod:`controllers.stability` and the base of the noise theory.
"""
from __future__ import annotations

import numpy as np

from avc.errors import InputError


def secondary_path(plant, f_hz, delay_samples: int = 1) -> np.ndarray:
    """S (n_f, K, J), complex: the ZOH response of the error outputs to the actuator inputs, delayed
    (read-only; up to 16 frequencies kept per plant, :meth:`plant.loop.Plant.memo`)."""
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    if f.size > 16:
        return _secondary_path(plant, f, delay_samples)
    return plant.memo(("S", f.tobytes(), int(delay_samples)), lambda: _secondary_path(plant, f, delay_samples))


def _secondary_path(plant, f, delay_samples):
    h = plant.frequency_response(f, inputs=list(plant.actuator_inputs), outputs=list(plant.error_outputs))
    s = h * np.exp(-2j * np.pi * f / plant.fs_hz * delay_samples)[:, None, None]
    s.flags.writeable = False
    return s


def zero_secondary_paths(plant) -> np.ndarray:
    """(K, J) bool: True where the actuator j -> error k path is identically zero (no feedthrough and,
    in every 2x2 block, c b = c A b = 0, so c A^n b = 0 for all n by Cayley-Hamilton)."""
    act, err = list(plant.actuator_inputs), list(plant.error_outputs)
    a = plant.a                                  # (4, nb): a11, a12, a21, a22
    b = plant.b[act]                             # (J, 2, nb)
    c = plant.c[err]                             # (K, 2, nb)
    ab0 = a[0] * b[:, 0] + a[1] * b[:, 1]        # (J, nb): A b per block
    ab1 = a[2] * b[:, 0] + a[3] * b[:, 1]
    cb = np.einsum("kib,jib->kjb", c, b)
    cab = c[:, None, 0] * ab0[None] + c[:, None, 1] * ab1[None]
    return (plant.d[np.ix_(err, act)] == 0) & ~np.any(cb != 0, axis=2) & ~np.any(cab != 0, axis=2)


def check_controllable(plant) -> None:
    """Refuse a plant on which some error output or some actuator has no path at all: the loop could
    not control it (and its stability bound would be meaningless)."""
    zero = zero_secondary_paths(plant)
    for k in np.flatnonzero(zero.all(axis=1)):
        name = plant.output_names[plant.error_outputs[k]]
        raise InputError(f"actuator_inputs: the path to error output {k} ({name!r}) is zero; nothing can be "
                         "controlled", parameter="actuator_inputs")
    for j in np.flatnonzero(zero.all(axis=0)):
        name = plant.input_names[plant.actuator_inputs[j]]
        raise InputError(f"actuator_inputs: actuator {j} ({name!r}) has a zero path to every error output; "
                         "it can control nothing (leave it out of actuator_inputs)", parameter="actuator_inputs")


def primary_path(plant, f_hz) -> np.ndarray:
    """(n_f, K, nd), complex: the sampled error response to a continuous tone on each disturbance input."""
    return plant.tone_response(np.atleast_1d(f_hz), inputs=list(plant.disturbance_inputs),
                               outputs=list(plant.error_outputs))


def impulse_responses(plant, n_taps: int, delay_samples: int = 1) -> np.ndarray:
    """(K, J, n_taps): impulse response of each secondary path S_kj = z^{-D_c} H_kj (read-only, made once
    per plant, :meth:`plant.loop.Plant.memo`)."""
    def make():
        K, J = len(plant.error_outputs), len(plant.actuator_inputs)
        out = np.zeros((K, J, int(n_taps)))
        for k, o in enumerate(plant.error_outputs):
            for j, i in enumerate(plant.actuator_inputs):
                out[k, j] = plant.impulse_response(int(n_taps), i, o, delay_samples)
        out.flags.writeable = False
        return out
    return plant.memo(("impulse_responses", int(n_taps), int(delay_samples)), make)


def siso_arrays(arrays, k: int = 0, j: int = 0):
    """The plain arrays of the path j -> k for :mod:`controllers.stability`: (a11, a12, a21, a22,
    g1, g2, b_act, hq, hqd, d_f) with the block input written as (g1, g2) = the ZOH gains and b_act a
    0/1 mask of the blocks the actuator drives."""
    a = arrays.a
    b0, b1 = arrays.bu[j, 0], arrays.bu[j, 1]
    mask = ((b0 != 0) | (b1 != 0)).astype(float)
    return (a[0], a[1], a[2], a[3], b0, b1, mask, arrays.ce[k, 0], arrays.ce[k, 1], float(arrays.deu[k, j]))


def notch_blocks(arrays, k: int = 0, j: int = 0):
    """(keep, b0, b1, c0, c1) of the path j -> k: the blocks the error sees and the actuator drives
    (a bool mask; the notch loop leaves the others out), and the block input and error rows."""
    b0, b1 = arrays.bu[j, 0], arrays.bu[j, 1]
    c0, c1 = arrays.ce[k, 0], arrays.ce[k, 1]
    return ((c0 != 0) | (c1 != 0)) & ((b0 != 0) | (b1 != 0)), b0, b1, c0, c1


def _delay(delay_samples) -> int:
    D = int(delay_samples)
    if D < 1:   # the delay line holds the command D samples; D = 0 would write onto a plant state
        raise InputError(f"delay_samples: must be >= 1 (the computational delay), got {delay_samples}",
                         parameter="delay_samples")
    return D


def notch_loop_matrix(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int = 1, k: int = 0,
                      j: int = 0) -> np.ndarray:
    """State matrix of "plant + delay + real two-weight narrowband FxLMS" on the path j -> k.

    With a tonal reference the two-weight controller is exactly the LTI filter (adaptive notch)
    G(z) = U/E = -mu [Re(conj(Shat) p) z - Re(Shat)] / (z^2 - 2 cos(w) z + 1), p = e^{jw}, per
    harmonic; the loop is LTI and stable iff this matrix has spectral radius < 1. Blocks the error
    cannot see or the actuator cannot drive are left out. State order: block states (first
    components, then second), the delay line z_1..z_D (f = z_D), two notch states per harmonic."""
    a = arrays.a
    keep, b0, b1, c0, c1 = notch_blocks(arrays, k, j)
    n = int(keep.sum())
    D = _delay(delay_samples)
    om = np.atleast_1d(omegas_rad)
    shg = np.atleast_1d(np.asarray(shat_gains, dtype=complex))
    nh = len(om)
    ns = 2 * n + D + 2 * nh
    A = np.zeros((ns, ns))
    idx = np.arange(n)
    A[idx, idx] = a[0][keep]
    A[idx, n + idx] = a[1][keep]
    A[n + idx, idx] = a[2][keep]
    A[n + idx, n + idx] = a[3][keep]
    iz = 2 * n
    A[idx, iz + D - 1] = b0[keep]
    A[n + idx, iz + D - 1] = b1[keep]
    C = np.concatenate([c0[keep], c1[keep]])
    ig = iz + D
    A[ig + 2 * np.arange(nh), :2 * n] = C
    A[iz:, iz:] = notch_controller_matrix(om, shg, mu, D, float(arrays.deu[k, j]))
    return A


def notch_controller_matrix(omegas_rad, shat_gains, mu: float, delay_samples: int, feedthrough: float) -> np.ndarray:
    """The controller's corner of :func:`notch_loop_matrix` (its last D + 2 H rows and columns): the
    delay line z_1..z_D and two notch states per harmonic, with the plant's feedthrough from the
    delayed command z_D back into each notch."""
    om = np.atleast_1d(omegas_rad)
    shg = np.atleast_1d(np.asarray(shat_gains, dtype=complex))
    D, nh = int(delay_samples), len(om)
    Ac = np.zeros((D + 2 * nh, D + 2 * nh))
    for m in range(1, D):
        Ac[m, m - 1] = 1.0
    for h in range(nh):
        p = np.exp(1j * om[h])
        r = D + 2 * h
        Ac[r, r] = 2 * np.cos(om[h])
        Ac[r, r + 1] = -1.0
        Ac[r + 1, r] = 1.0
        Ac[r, D - 1] += feedthrough
        Ac[0, r] = -mu * np.real(np.conj(shg[h]) * p)
        Ac[0, r + 1] = mu * np.real(shg[h])
    return Ac


def notch_output_rows(arrays, n_harm: int, delay_samples: int = 1, k: int = 0, j: int = 0):
    """(c_y, b_sensor, b_command) of :func:`notch_loop_matrix`'s state: the physical error output row,
    and the input columns of sensor noise (into every notch) and of command noise (into the delay line)."""
    keep, b0, b1, c0, c1 = notch_blocks(arrays, k, j)
    n = int(keep.sum())
    D = _delay(delay_samples)
    ns = 2 * n + D + 2 * n_harm
    cy = np.zeros(ns)
    cy[:n], cy[n:2 * n] = c0[keep], c1[keep]
    cy[2 * n + D - 1] += float(arrays.deu[k, j])
    bs = np.zeros(ns)
    bs[2 * n + D + 2 * np.arange(n_harm)] = 1.0
    bc = np.zeros(ns)
    bc[2 * n] = 1.0
    return cy, bs, bc


def model_override(model, J: int, K: int, nh: int):
    """The secondary-path model a user gives, as the engine's ``model_override``: None for "exact", else
    ("plant", Plant), ("gains", (K, J, H) complex: per-line gains) or ("fir", (K, J, M): impulse
    responses, (M,) for one path). ``J``, ``K``, ``nh``: actuators, error sensors, lines."""
    if isinstance(model, str):
        if model != "exact":
            raise InputError(f"model: 'exact', an FIR array, a Plant or per-line gains, got {model!r}",
                             parameter="model")
        return None
    from plant.loop import Plant

    if isinstance(model, Plant):
        return ("plant", model)
    arr = np.asarray(model)
    if np.iscomplexobj(arr):
        g = arr.reshape(K, J, nh) if arr.size == K * J * nh else None
        if g is None:
            raise InputError(f"model: per-line gains must have K x J x lines = {K} x {J} x {nh} entries, got {arr.shape}",
                             parameter="model")
        return ("gains", g)
    fir = arr.astype(float)
    if fir.ndim == 1:
        fir = fir[None, None, :]
    if fir.ndim != 3 or fir.shape[:2] != (K, J) or fir.shape[2] < 1 or not np.all(np.isfinite(fir)):
        raise InputError(f"model: an FIR model must be (M,) for one path or (K, J, M) = ({K}, {J}, M), got {arr.shape}",
                         parameter="model")
    return ("fir", np.ascontiguousarray(fir))
