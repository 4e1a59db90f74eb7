"""Noise at a controlled line: the converged narrowband loop driven by white noise, exactly.

:func:`line_noise_power` gives the expected single-bin DFT power of the physical error at a line when
unit-variance white noise enters at the error sensor or at the actuator command of the converged
narrowband loop (the exact LTI notch-filter model, :func:`avc.engine.paths.notch_loop_matrix`).
With the loop matrix A = V diag(lambda) V^{-1}, the stationary covariance, the autocovariance
R(m) = c A^m P c and the windowed sum over m are all closed forms in the eigenvalues: one eigen-
decomposition instead of a Lyapunov solve and N matrix-vector products. The decomposition uses the
loop's structure (modal plant blocks, a small controller, rank-one couplings): O(n^2) in the plant's
states, where a dense one is O(n^3) (9 ms on the 75-mode rotor, seconds on a plant of thousands).
"""
from __future__ import annotations

import numpy as np

from avc.engine.paths import _delay, notch_blocks, notch_controller_matrix, notch_loop_matrix, notch_output_rows
from avc.errors import InputError, StabilityError


def _weighted_geometric(q: np.ndarray, N: int) -> np.ndarray:
    """G(q) = sum_{m=1}^{N-1} (N - m) q^m, elementwise (complex q, |q| < 1), in closed form:
    q [(N - 1) - N q + q^N] / (1 - q)^2."""
    return q * ((N - 1) - N * q + q ** N) / (1.0 - q) ** 2


def line_noise_power(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int, n_window: int,
                     inject: str = "sensor", harmonic_index: int = 0, k: int = 0, j: int = 0) -> float:
    """Expected E|X_h|^2, X_h = (2/N) sum_n y(n) e^{-j w_h n} over N = ``n_window`` samples, of the
    physical error y (sensor k) when unit-variance white noise drives the converged narrowband loop of
    actuator j on sensor k:

    * ``inject="sensor"``: the noise is m2 at the error sensor: y = -T m2 with T = 1 - sensitivity,
      T(w_h) = 1, so a wide notch gives the white floor 4 sigma^2/N and a notch narrower than the bin less;
    * ``inject="command"``: the noise adds to the actuator command (reference noise fed through the
      converged weights, variance |w|^2 sigma_1^2 per unit here); it reaches y through S and is then
      suppressed by the loop's own sensitivity at the line.

    Exact for the sensor case (the loop is LTI); for the command case the noise terms of the weight
    update are neglected (second order in the noise). E|X|^2 = (4/N^2) [N R(0) + 2 sum_{m=1}^{N-1}
    (N - m) R(m) cos(w_h m)] with R the output autocovariance. Units: (error unit)^2 per unit noise
    variance.
    """
    return line_noise_powers(arrays, omegas_rad, shat_gains, mu, delay_samples, [n_window], inject,
                             harmonic_index, k, j)[0]


def line_noise_powers(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int, windows,
                      inject: str = "sensor", harmonic_index: int = 0, k: int = 0, j: int = 0,
                      modes=None) -> list:
    """:func:`line_noise_power` for several window lengths from one eigen-decomposition. ``modes``: what
    :func:`noise_modes` returned for these arguments (computed here if not given)."""
    if inject not in ("sensor", "command"):
        raise InputError(f"inject must be 'sensor' or 'command', got {inject!r}", parameter="inject")
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    lam, alpha = noise_modes(arrays, om, shat_gains, mu, delay_samples, inject, k, j) if modes is None else modes
    if np.max(np.abs(lam)) >= 1.0:
        raise StabilityError(f"mu={mu:.4g}: the loop is unstable, no steady noise level")
    w0 = float(om[harmonic_index])
    e = np.exp(1j * w0)
    r0 = float(np.sum(alpha).real)
    out = []
    for N in windows:
        N = int(N)
        s = np.sum(alpha * (_weighted_geometric(lam * e, N) + _weighted_geometric(lam / e, N))).real  # 2 sum cos
        out.append(4.0 * (N * r0 + s) / (N * N))
    return out


def noise_modes(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int, inject: str = "sensor",
                k: int = 0, j: int = 0):
    """(lambda, alpha): the eigenvalues of the notch loop matrix and the weights with which they make
    the output autocovariance, R(m) = Re sum_i alpha_i lambda_i^m, for unit white noise at ``inject``:
    the costly part of :func:`line_noise_powers`, the same for every line and window of a run.

    Solved on the loop's structure (:func:`structured_modes`, O(n^2)); where that solution does not
    pass its own checks (a repeated pole, a mode the loop does not couple, an ill-conditioned
    eigenvalue), by the dense eigen-decomposition of the loop matrix (:func:`dense_modes`, O(n^3))."""
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):   # a failed check falls back below
        modes = structured_modes(arrays, om, shat_gains, mu, delay_samples, inject, k, j)
    return dense_modes(arrays, om, shat_gains, mu, delay_samples, inject, k, j) if modes is None else modes


def dense_modes(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int, inject: str = "sensor",
                k: int = 0, j: int = 0):
    """:func:`noise_modes` by one dense eigen-decomposition of :func:`avc.engine.paths.notch_loop_matrix`."""
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    A = notch_loop_matrix(arrays, om, shat_gains, mu, delay_samples, k, j)
    from plant._blas import limited

    with limited(1):    # small dense LAPACK: one thread, so the figure never depends on it
        lam, V = np.linalg.eig(A)
        cy, bs, bc = notch_output_rows(arrays, len(om), delay_samples, k, j)
        beta = np.linalg.solve(V, bs if inject == "sensor" else bc)   # the noise input in the eigenbasis
        gam = cy @ V                             # the output row in the eigenbasis
    return lam, _autocovariance_weights(lam, beta, gam)


def _autocovariance_weights(lam, beta, gam):
    """alpha with R(m) = Re sum_i alpha_i lam_i^m, from the noise input (beta) and the output row (gam)
    in the eigenbasis: the stationary covariance there is P~_il = beta_i conj(beta_l) / (1 - lam_i
    conj(lam_l)), and R(m) = c A^m P c = sum_i gam_i lam_i^m (P~ conj(gam))_i (P = V P~ V^H, c real)."""
    Pt = np.outer(beta, beta.conj()) / (1.0 - np.outer(lam, lam.conj()))
    return gam * (Pt @ gam.conj())


ABERTH_ITERATIONS = 80     # a handful from the first-order starts; the cap only ends a failed search
ROOT_TOL = 1e-14           # relative size of the last Aberth correction of every root
RESIDUAL_TOL = 1e-9        # |A v - z v| / (|A| |v|) of every eigenvector the structure gives
WEAK_SHIFT = 1e-13         # a pole moved less than this (|z| <= 1) is a root to round-off, its weight negligible
CONDITION_MIN = 1e-10      # |y^T v| / (|y| |v|): an eigenvalue this ill-conditioned goes to the dense solver


def structured_modes(arrays, omegas_rad, shat_gains, mu: float, delay_samples: int, inject: str = "sensor",
                     k: int = 0, j: int = 0):
    """:func:`noise_modes` from the loop's structure, or None where its checks fail.

    In each plant block's eigenbasis the loop matrix is [[Lambda, bt e^T], [u ct, A_c]]: the plant poles
    lambda_i (diagonal), the controller corner A_c (:func:`avc.engine.paths.notch_controller_matrix`),
    and one rank-one coupling each way (the delayed command z_D = e^T w drives the plant through bt;
    the error ct q enters every notch through u). Its eigenvalues are the roots of the characteristic
    polynomial prod(z - lambda_i) det(z - A_c) (1 - G(z) H(z)), G = sum_i r_i/(z - lambda_i) (r = ct bt,
    the plant's path) and H = e^T (z - A_c)^{-1} u (the controller's), found all at once by the Aberth
    iteration from the first-order perturbed poles. The right and left eigenvectors are then closed
    forms, v = [bt/(z - lambda); G (z - A_c)^{-1} u] and y = [ct/(z - lambda); G (z - A_c)^{-T} e], with
    y^T v = -G' - G^2 H'. Checked before use: the roots sum to the trace, every v has a residual below
    RESIDUAL_TOL and every eigenvalue a condition above CONDITION_MIN."""
    keep, b0, b1, c0, c1 = notch_blocks(arrays, k, j)
    D = _delay(delay_samples)
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    dfe = float(arrays.deu[k, j])
    Ac = notch_controller_matrix(om, shat_gains, mu, D, dfe)
    a11, a12, a21, a22 = (np.asarray(x)[keep] for x in arrays.a)
    plant = _block_eigen(a11, a12, a21, a22, b0[keep], b1[keep], c0[keep], c1[keep])
    if plant is None:
        return None
    lam, bt, ct = plant
    r = ct * bt
    m = Ac.shape[0]
    notch_rows = D + 2 * np.arange(len(om))

    def controller(z):      # (z - A_c)^{-1} for each z: (len(z), m, m); NaN where z is a controller pole
        try:
            return np.linalg.inv(z[:, None, None] * np.eye(m) - Ac[None])
        except np.linalg.LinAlgError:
            return np.full((len(z), m, m), np.nan, complex)

    def log_derivative(z):  # Phi'/Phi of the characteristic polynomial at each z
        dz = 1.0 / (z[:, None] - lam[None, :])
        G, dG = dz @ r, -(dz * dz) @ r
        R = controller(z)
        H = R[:, D - 1, notch_rows].sum(axis=1)
        dH = -np.einsum("ni,nik->nk", R[:, D - 1, :], R[:, :, notch_rows]).sum(axis=1)
        F = 1.0 - G * H
        return dz.sum(axis=1) + np.trace(R, axis1=1, axis2=2) + (-dG * H - G * dH) / F

    starts, weak = _first_order_starts(lam, r, Ac, controller, D, notch_rows)
    # a pole the loop barely moves (shift below WEAK_SHIFT) stays where its first-order shift puts it:
    # its root is that to round-off, and its weight in R(m) is of the order of the shift squared
    z_weak = starts[:len(lam)][weak]

    def log_derivative_deflated(z):
        return log_derivative(z) - (1.0 / (z[:, None] - z_weak[None, :])).sum(axis=1)

    rest = np.concatenate([starts[:len(lam)][~weak], starts[len(lam):]])
    z = _aberth(log_derivative_deflated, rest)
    if z is None:
        return None
    if abs(z.sum() + z_weak.sum() - (lam.sum() + np.trace(Ac))) > 1e-10 * (np.abs(z).sum() + np.abs(z_weak).sum() + 1.0):
        return None
    dz = 1.0 / (z[:, None] - lam[None, :])
    G, dG = dz @ r, -(dz * dz) @ r
    R = controller(z)
    Ru = R[:, :, notch_rows].sum(axis=2)                 # (z - A_c)^{-1} u
    eR = R[:, D - 1, :]                                  # e^T (z - A_c)^{-1}
    H = Ru[:, D - 1]
    dH = -np.einsum("ni,ni->n", eR, Ru)
    v_norm = np.sqrt(np.sum(np.abs(dz * bt) ** 2, axis=1) + np.abs(G) ** 2 * np.sum(np.abs(Ru) ** 2, axis=1))
    y_norm = np.sqrt(np.sum(np.abs(dz * ct) ** 2, axis=1) + np.abs(G) ** 2 * np.sum(np.abs(eR) ** 2, axis=1))
    a_norm = np.sqrt(np.sum(a11 ** 2 + a12 ** 2 + a21 ** 2 + a22 ** 2) + np.sum(b0[keep] ** 2 + b1[keep] ** 2)
                     + len(om) * np.sum(c0[keep] ** 2 + c1[keep] ** 2) + np.sum(Ac ** 2))
    residual = np.sqrt(np.sum(np.abs(bt) ** 2)) * np.abs(1.0 - G * H)   # |A v - z v|: only the q rows
    yv = -dG - G * G * dH
    if not (np.all(residual <= RESIDUAL_TOL * a_norm * v_norm)
            and np.all(np.abs(yv) >= CONDITION_MIN * v_norm * y_norm)):
        return None
    y_in = G * (eR[:, notch_rows].sum(axis=1) if inject == "sensor" else eR[:, 0])
    beta = y_in / yv
    gam = G * (1.0 + dfe * H)
    alpha = _autocovariance_weights(z, beta, gam)
    return np.concatenate([z, z_weak]), np.concatenate([alpha, np.zeros(len(z_weak), complex)])


def _block_eigen(a11, a12, a21, a22, b0, b1, c0, c1):
    """The plant blocks in their eigenbases: (lambda, bt, ct), each (2 n,), the first eigenvalue of every
    block, then the second; None if a block is defective (a repeated eigenvalue) or two blocks share
    an eigenvalue (then a mode the loop does not couple can hide)."""
    n = len(a11)
    tr, det = a11 + a22, a11 * a22 - a12 * a21
    disc = np.sqrt((0.25 * tr * tr - det).astype(complex))
    lam = np.concatenate([0.5 * tr + disc, 0.5 * tr - disc])
    A11, A12, A21, A22 = (np.tile(x, 2) for x in (a11, a12, a21, a22))
    v1 = np.stack([A12 + 0j, lam - A11])                 # (a11 - l) x + a12 y = 0
    v2 = np.stack([lam - A22, A21 + 0j])                 # a21 x + (a22 - l) y = 0
    use1 = np.linalg.norm(v1, axis=0) >= np.linalg.norm(v2, axis=0)
    V = np.where(use1, v1, v2)
    V = V / np.linalg.norm(V, axis=0)
    t1, t2 = V[:, :n], V[:, n:]
    det_t = t1[0] * t2[1] - t2[0] * t1[1]
    scale = np.abs(tr) + np.abs(a12) + np.abs(a21) + 1e-300
    if n == 0 or np.any(np.abs(det_t) < 1e-8) or np.any(np.abs(disc) < 1e-8 * scale):
        return None
    srt = np.sort_complex(lam)
    if np.any(np.abs(np.diff(srt)) <= 1e-12 * (np.abs(srt[1:]) + 1e-300)):
        return None
    bt = np.concatenate([(t2[1] * b0 - t2[0] * b1) / det_t, (t1[0] * b1 - t1[1] * b0) / det_t])
    ct = np.concatenate([c0 * t1[0] + c1 * t1[1], c0 * t2[0] + c1 * t2[1]])
    return lam, bt, ct


def _first_order_starts(lam, r, Ac, controller, D, notch_rows):
    """Starting points of the Aberth iteration: each plant pole moved by its first-order shift
    r_i H / (1 - G_{!=i} H) (the exact root when the other terms are small), and the controller's
    eigenvalues, nudged apart so that no two starts coincide; and which plant poles move by less than
    WEAK_SHIFT."""
    H = controller(lam)[:, D - 1, notch_rows].sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        off = 1.0 / (lam[:, None] - lam[None, :])
    np.fill_diagonal(off, 0.0)
    shift = r * H / (1.0 - (off @ r) * H)
    gap = np.abs(lam[:, None] - lam[None, :]) + np.diag(np.full(len(lam), np.inf))
    ok = np.isfinite(shift) & (np.abs(shift) < 0.25 * gap.min(axis=1))
    weak = ok & (np.abs(shift) <= WEAK_SHIFT)
    z_plant = lam + np.where(ok, shift, 1e-9 * (1.0 + np.abs(lam)))
    kappa = np.linalg.eigvals(Ac)
    z_ctrl = kappa + 1e-4 * np.exp(1j * (0.7 + 2.0 * np.pi * np.arange(len(kappa)) / max(len(kappa), 1)))
    return np.concatenate([z_plant, z_ctrl]), weak


def _aberth(log_derivative, z0):
    """All roots of a polynomial given its log-derivative p'/p, by the Aberth-Ehrlich iteration from
    z0 (one start per root); None if it has not converged within ABERTH_ITERATIONS."""
    z = np.array(z0, dtype=complex)
    active = np.ones(len(z), bool)
    for _ in range(ABERTH_ITERATIONS):
        idx = np.flatnonzero(active)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            newton = 1.0 / log_derivative(z[idx])
            inv = 1.0 / (z[idx, None] - z[None, :])
            inv[np.arange(len(idx)), idx] = 0.0
            step = newton / (1.0 - newton * inv.sum(axis=1))
        if not np.all(np.isfinite(step)):
            return None
        z[idx] -= step
        active[idx[np.abs(step) <= ROOT_TOL * (1.0 + np.abs(z[idx]))]] = False
        if not active.any():
            return z
    return None
