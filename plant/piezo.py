"""Piezo stack actuator in the frequency domain (docs/piezo.rst; Eqs. 15-19 with Eq. 17 corrected).

All quantities are peak amplitudes (complex phasors) in SI units.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PiezoParams:
    """PSt1000/16/20 VS25 (Table 2). d33 is the stack's effective constant Delta_l0 / V_max."""

    v_max_v: float = 1000.0
    stroke_m: float = 17e-6
    length_m: float = 35e-3
    diameter_m: float = 25e-3
    capacitance_f: float = 150e-9
    stiffness_n_per_m: float = 4e8
    resonance_hz: float = 35e3
    coupling_k2: float = 0.3

    @property
    def d33_m_per_v(self) -> float:
        return self.stroke_m / self.v_max_v

    @property
    def blocked_force_n(self) -> float:
        return self.stiffness_n_per_m * self.stroke_m


@dataclass(frozen=True)
class PiezoDrive:
    """Drive needed to deliver force F_r; arrays over frequency (complex where phasors)."""

    blocked_force_n: np.ndarray   # F_b (complex)
    voltage_v: np.ndarray         # V_3 (complex)
    admittance_s: np.ndarray      # Y = I/V (complex, siemens)
    current_a: np.ndarray         # I_3 (complex)
    power_va: np.ndarray          # W_A = |V|^2 |Y| / 2 (real)
    z_ratio: np.ndarray           # |Z_ext| / |Z_p| (real)
    stroke_m: np.ndarray          # |x_r| = |H_rr F_r| (real), the stack's own stroke


def piezo_drive(omega_rad_s, force_n, h_rr_m_per_n, piezo: PiezoParams = PiezoParams()) -> PiezoDrive:
    """Voltage, current and apparent power to deliver ``force_n`` (complex F_r) against a
    structure of receptance ``h_rr_m_per_n`` at the actuator coordinate (complex, m/N).

    Z_ext = 1/(s H_rr), Z_p = K_p/s:  F_b = F_r (1 + K_p H_rr);  V = F_b / (K_p d33);
    Y = s C0 [1 - k^2 / (1 + K_p H_rr)];  I = Y V;  W_A = |V|^2 |Y| / 2.
    """
    w = np.asarray(omega_rad_s, dtype=float)
    F = np.asarray(force_n, dtype=complex)
    H = np.asarray(h_rr_m_per_n, dtype=complex)
    Kp = piezo.stiffness_n_per_m
    s = 1j * w
    g = 1.0 + Kp * H
    Fb = F * g
    V = Fb / (Kp * piezo.d33_m_per_v)
    Y = s * piezo.capacitance_f * (1.0 - piezo.coupling_k2 / g)
    I = Y * V
    W = 0.5 * np.abs(V) ** 2 * np.abs(Y)
    z_ratio = np.abs(1.0 / (s * H)) / np.abs(Kp / s)   # = 1 / (Kp |H|)
    return PiezoDrive(blocked_force_n=Fb, voltage_v=V, admittance_s=Y, current_a=I, power_va=W,
                      z_ratio=z_ratio, stroke_m=np.abs(H * F))
