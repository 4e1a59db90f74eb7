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
