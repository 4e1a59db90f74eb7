"""Modal solution of an FE model and the modal plant that everything downstream uses.

Units: SI throughout (rad/s, m, N, kg).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ModalPlant:
    """A proportionally damped structure in modal coordinates.

    q_i'' + 2 zeta_i omega_i q_i' + omega_i^2 q_i = b_modal[i, :] @ u

    * ``omega_rad_s`` (n,): natural frequencies; exactly 0.0 for rigid-body modes.
    * ``zeta`` (n,): modal damping ratios (0 for rigid-body modes).
    * ``b_modal`` (n, n_in): modal participation of each input column, Phi^T f_k.
    * ``c_disp`` (n_out, n): physical displacement of each output, x_j = c_disp[j] @ q
      (rows of Phi, or d^T Phi for a relative output).
    * ``input_names``, ``output_names``: labels, e.g. ("te", "c3") and ("housing", "actuator").
    The acceleration of output j is c_disp[j] @ q''.
    """

    omega_rad_s: np.ndarray
    zeta: np.ndarray
    b_modal: np.ndarray
    c_disp: np.ndarray
    input_names: tuple = ()
    output_names: tuple = ()
    labels: tuple = field(default=())  # a short label per mode (may be empty)

    @property
    def n_modes(self) -> int:
        return int(self.omega_rad_s.shape[0])

    def receptance(self, f_hz, inputs=None, outputs=None) -> np.ndarray:
        """Displacement FRF H(iw) by the modal sum (Eq. 8), shape (n_f, n_out, n_in), complex."""
        w = 2.0 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
        b = self.b_modal if inputs is None else self.b_modal[:, inputs]
        c = self.c_disp if outputs is None else self.c_disp[outputs, :]
        s = 1j * w[:, None]
        den = s * s + 2.0 * self.zeta[None, :] * self.omega_rad_s[None, :] * s + self.omega_rad_s[None, :] ** 2
        g = 1.0 / den  # (n_f, n)
        return np.einsum("om,fm,mi->foi", c, g, b)


@dataclass(frozen=True)
class ModalSolution:
    """Mass-normalised modes: phi^T M phi = I, phi^T K phi = diag(omega^2)."""

    omega_rad_s: np.ndarray   # (n,), rigid-body modes set to exactly 0
    phi: np.ndarray           # (N, n)
    zeta: np.ndarray          # (n,)

    @property
    def f_hz(self) -> np.ndarray:
        return self.omega_rad_s / (2 * np.pi)


def modal_solution(M: np.ndarray, K: np.ndarray, zeta: float = 0.05, rigid_below_hz: float = 0.1) -> ModalSolution:
    """Solve K phi = w^2 M phi with scipy.linalg.eigh (on one BLAS thread); mass-normalised; modes below
    ``rigid_below_hz`` are rigid-body (omega = 0, zeta = 0); the others get modal damping ``zeta``."""
    from scipy.linalg import eigh
    from plant._blas import limited

    # one BLAS thread: a multi-threaded LAPACK sums in another order, and the eigenvalues of a refined
    # rotor then move by ~1e-8 Hz with the machine's core count (results must not depend on it)
    with limited(1):
        lam, phi = eigh(K, M)
    lam = np.where(lam < 0, 0.0, lam)
    omega = np.sqrt(lam)
    rigid = omega < 2 * np.pi * rigid_below_hz
    omega = np.where(rigid, 0.0, omega)
    # fix the sign of each mode so the largest entry is positive (deterministic output)
    idx = np.argmax(np.abs(phi), axis=0)
    sgn = np.sign(phi[idx, np.arange(phi.shape[1])])
    phi = phi * sgn
    z = np.where(rigid, 0.0, float(zeta))
    return ModalSolution(omega_rad_s=omega, phi=phi, zeta=z)


def damping_matrix(M: np.ndarray, ms: ModalSolution) -> np.ndarray:
    """C = M Phi diag(2 zeta omega) Phi^T M (the physical damping of the modal model)."""
    MP = M @ ms.phi
    return MP @ np.diag(2 * ms.zeta * ms.omega_rad_s) @ MP.T


def state_space(plant: ModalPlant):
    """The modal plant as a python-control state space: states [q; q'], outputs = displacements."""
    import control

    n = plant.n_modes
    W = np.diag(plant.omega_rad_s)
    Z = np.diag(plant.zeta)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-W @ W, -2 * Z @ W]])
    B = np.vstack([np.zeros_like(plant.b_modal), plant.b_modal])
    C = np.hstack([plant.c_disp, np.zeros_like(plant.c_disp)])
    D = np.zeros((plant.c_disp.shape[0], plant.b_modal.shape[1]))
    return control.ss(A, B, C, D, inputs=list(plant.input_names) or None,
                      outputs=list(plant.output_names) or None)
