"""The piezo stack in the time domain (concepts 3 and 4; docs/piezo.rst).

The stack is a spring K_p in series with its free stroke d33 V, so the structure sees
F_r = K_p (d33 V - x_r), i.e.

    V(t) = (F_r(t) + K_p x_r(t)) / (K_p d33)

with x_r the TOTAL displacement at the actuator coordinate (the part the TE drives included).
Per harmonic h of the steady signals: V_h from a single-bin DFT, then (Eq. 18-19)
Y = s C0 [1 - k^2/(1 + K_p H_rr)], I_h = Y V_h, W_A = |V_h|^2 |Y| / 2.
The paper's frequency-domain figure keeps only x_r = H_rr F_r: V_fd = F_h (1 + K_p H_rr)/(K_p d33);
both are reported, with their ratio in dB.

Limits: the drive range 0-1000 V, used as +-500 V about a 500 V bias (the AC swing of V(t) must stay
within +-v_max/2 of its mean), and the 17 um stroke (peak |x_r| about its linear trend).
Units: SI (N, m, V, A, VA, F, N/m, m/V); frequencies in Hz at the edge.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from avc.errors import InputError

K_P_N_PER_M = 4e8
D33_M_PER_V = 1.7e-8
C0_F = 150e-9
K2 = 0.3
V_MAX_V = 1000.0
STROKE_MAX_M = 17e-6


@dataclass
class PiezoTimeResult:
    """Per-harmonic lists (complex values as amplitude + phase); time-domain ("td") and the paper's
    frequency-domain ("fd", x_r = H_rr F_r only) figures side by side."""

    harmonics: list
    f_hz: list
    voltage_amp_v: list          # |V_h| time domain
    voltage_phase_rad: list
    voltage_fd_amp_v: list       # |V_h| paper's Eq. 16
    td_vs_fd_db: list            # 20 log10(|V_td| / |V_fd|)
    current_amp_a: list
    current_fd_amp_a: list
    power_va: list
    power_fd_va: list
    admittance_abs_s: list
    v_mean_v: float              # mean of V(t) (static part; the bias covers it)
    v_swing_v: float             # max |V(t) - mean|
    v_peak_to_peak_v: float
    stroke_m: float              # peak |x_r - trend|
    within_voltage: bool         # swing <= v_max/2 (+-500 V about a 500 V bias)
    within_stroke: bool          # stroke <= 17 um
    within_limits: bool
    verdict: str

    def to_dict(self) -> dict:
        return asdict(self)


def _pos(name, v):
    v = float(v)
    if not math.isfinite(v) or v <= 0:
        raise InputError(f"{name} must be a positive finite number, got {v}", parameter=name)
    return v


def piezo_time(force_n: np.ndarray, x_r_m: np.ndarray, phase_rad: np.ndarray, harmonics, mesh_hz: float,
               h_rr_m_per_n, k_p_n_per_m: float = K_P_N_PER_M, d33_m_per_v: float = D33_M_PER_V,
               c0_f: float = C0_F, k2: float = K2, v_max_v: float = V_MAX_V,
               stroke_max_m: float = STROKE_MAX_M) -> PiezoTimeResult:
    """Voltage, current, power and limits from the steady actuator force F_r(t) [N] and the total
    actuator-coordinate displacement x_r(t) [m] over a window of whole mesh periods.

    ``phase_rad`` (N,) is the mesh phase over the window; ``h_rr_m_per_n`` (H,) the receptance at the
    actuator coordinate at each harmonic (complex, m/N), for Eq. 18 and the paper's figure.
    """
    F = np.asarray(force_n, dtype=float)
    x = np.asarray(x_r_m, dtype=float)
    ph = np.asarray(phase_rad, dtype=float)
    if not (F.shape == x.shape == ph.shape) or F.ndim != 1 or F.size < 2:
        raise InputError(f"force_n, x_r_m and phase_rad must be 1-D of equal length >= 2, got "
                         f"{F.shape}, {x.shape}, {ph.shape}")
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(x))):
        raise InputError("force_n and x_r_m must be finite (a diverged run has no piezo figures)")
    kp, d33, c0 = _pos("k_p_n_per_m", k_p_n_per_m), _pos("d33_m_per_v", d33_m_per_v), _pos("c0_f", c0_f)
    vmax, smax = _pos("v_max_v", v_max_v), _pos("stroke_max_m", stroke_max_m)
    if not (0.0 <= float(k2) < 1.0):
        raise InputError(f"k2 must lie in [0, 1), got {k2}", parameter="k2")
    h = np.atleast_1d(np.asarray(harmonics, dtype=float))
    hrr = np.atleast_1d(np.asarray(h_rr_m_per_n, dtype=complex))
    if hrr.shape != h.shape:
        raise InputError(f"h_rr_m_per_n needs one value per harmonic ({h.size}), got {hrr.size}")
    v_t = (F + kp * x) / (kp * d33)
    E = np.exp(-1j * h[:, None] * ph[None, :]) * (2.0 / F.size)
    V = E @ v_t
    Fh = E @ F
    w = 2 * np.pi * h * float(mesh_hz)
    s = 1j * w
    g = 1.0 + kp * hrr
    Y = s * c0 * (1.0 - k2 / g)
    I = Y * V
    W = 0.5 * np.abs(V) ** 2 * np.abs(Y)
    V_fd = Fh * g / (kp * d33)
    I_fd = Y * V_fd
    W_fd = 0.5 * np.abs(V_fd) ** 2 * np.abs(Y)
    vm = float(np.mean(v_t))
    swing = float(np.max(np.abs(v_t - vm)))
    tt = np.arange(x.size)
    xd = x - np.polyval(np.polyfit(tt, x, 1), tt)
    stroke = float(np.max(np.abs(xd)))
    # (relative 1e-9 slack: a run clamped to the window sits on its edge to rounding)
    okv = swing <= 0.5 * vmax * (1 + 1e-9)
    oks = stroke <= smax * (1 + 1e-9)
    msgs = []
    if not okv:
        msgs.append(f"needs a {swing:.0f} V swing, more than +-{0.5 * vmax:.0f} V about the bias")
    if not oks:
        msgs.append(f"needs {stroke * 1e6:.2f} um stroke, more than {smax * 1e6:.1f} um")
    return PiezoTimeResult(
        harmonics=[int(k) for k in h], f_hz=(h * float(mesh_hz)).tolist(),
        voltage_amp_v=np.abs(V).tolist(), voltage_phase_rad=np.angle(V).tolist(),
        voltage_fd_amp_v=np.abs(V_fd).tolist(),
        td_vs_fd_db=(20 * np.log10(np.maximum(np.abs(V), 1e-300) / np.maximum(np.abs(V_fd), 1e-300))).tolist(),
        current_amp_a=np.abs(I).tolist(), current_fd_amp_a=np.abs(I_fd).tolist(),
        power_va=W.tolist(), power_fd_va=W_fd.tolist(), admittance_abs_s=np.abs(Y).tolist(),
        v_mean_v=vm, v_swing_v=swing, v_peak_to_peak_v=float(np.ptp(v_t)), stroke_m=stroke,
        within_voltage=bool(okv), within_stroke=bool(oks), within_limits=bool(okv and oks),
        verdict=(f"within the 0-{vmax:.0f} V (+-{0.5 * vmax:.0f} V about the bias) and {smax * 1e6:.0f} um limits"
                 if okv and oks else "; ".join(msgs)))


def piezo_from_result(result, h_rr_m_per_n, actuator: int = 0, **constants) -> PiezoTimeResult:
    """:func:`piezo_time` of one actuator on the steady tail of an
    :class:`avc.engine.result.ClosedLoopResult` (whole base periods at the end of the tail)."""
    from avc.engine.metrics import tail_window

    if result.diverged:
        raise InputError(f"the run {result.verdict}: no steady signals for the piezo figures")
    nw = tail_window(len(result.tail_f), result.fs_hz, result.mesh_hz)
    j = int(actuator)
    return piezo_time(result.tail_f[-nw:, j], result.tail_x[-nw:, j], result.tail_phase_rad[-nw:], result.harmonics,
                      result.mesh_hz, h_rr_m_per_n, **constants)
