"""Excitation signals: the gear transmission error, the tachometer phase, seeded noise.

Transmission error (docs/rotor.rst)::

    e(t) = sum_h e_h cos(h phi_m(t) + phi_h),   phi_m(t) = z * phi_s(t),   phi_s(t) = 2 pi int n(t) dt

with the shaft speed n(t) [rev/s] constant or ramping linearly (run-up), z teeth (default 27), so the
mesh frequency is f_m = z n. The tachometer gives the shaft phase phi_s; the reference generator
multiplies it by z (and by h for harmonic h).

Units: SI inside (s, rad, m); rpm and Hz only at this module's edge (``rpm``, ``mesh_hz``).
Bad input raises ValueError (plant never imports avc).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from plant.errors import PlantInputError

DEFAULT_TEETH = 27
DEFAULT_TE_M = 10e-6


@dataclass(frozen=True)
class MeshExcitation:
    """Sampled excitation. ``t_s`` (N,) [s]; ``shaft_phase_rad`` (N,) the tachometer phase;
    ``mesh_phase_rad`` (N,) = z * shaft phase; ``mesh_hz`` (N,) instantaneous mesh frequency;
    ``te_m`` (N,) transmission error [m]; ``harmonics`` (H,), ``te_amp_m`` (H,), ``te_phase_rad`` (H,)."""

    fs_hz: float
    t_s: np.ndarray
    shaft_phase_rad: np.ndarray
    mesh_phase_rad: np.ndarray
    mesh_hz: np.ndarray
    te_m: np.ndarray
    harmonics: np.ndarray
    te_amp_m: np.ndarray
    te_phase_rad: np.ndarray
    teeth: int = DEFAULT_TEETH

    @property
    def n_samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def constant_speed(self) -> bool:
        return bool(np.ptp(self.mesh_hz) == 0.0)


def _finite_pos(name, v):
    v = float(v)
    if not np.isfinite(v) or v <= 0:
        raise PlantInputError(f"{name} must be a positive finite number, got {v}")
    return v


def mesh_excitation(fs_hz: float, duration_s: float, rpm=None, mesh_hz=None, teeth: int = DEFAULT_TEETH,
                    te_amp_m=(DEFAULT_TE_M,), te_phase_rad=None, harmonics=None) -> MeshExcitation:
    """Transmission error and mesh phase at ``fs_hz`` [Hz] for ``duration_s`` [s].

    Speed: ``rpm`` (shaft speed, a number, or a pair (start, end) for a linear run-up) or
    ``mesh_hz`` (mesh frequency, number or pair); exactly one of them. ``te_amp_m`` [m] per harmonic
    h = 1, 2, ... (or the explicit ``harmonics``), ``te_phase_rad`` [rad] per harmonic (default 0).
    """
    fs = _finite_pos("fs_hz", fs_hz)
    dur = _finite_pos("duration_s", duration_s)
    teeth = int(teeth)
    if teeth < 1:
        raise PlantInputError(f"teeth must be >= 1, got {teeth}", parameter="teeth")
    if (rpm is None) == (mesh_hz is None):
        raise PlantInputError("give exactly one of rpm or mesh_hz")
    if rpm is not None:
        sp = np.atleast_1d(np.asarray(rpm, dtype=float)) / 60.0  # rev/s
    else:
        sp = np.atleast_1d(np.asarray(mesh_hz, dtype=float)) / teeth
    if sp.size not in (1, 2) or not np.all(np.isfinite(sp)) or np.any(sp < 0):
        raise PlantInputError(f"speed must be one value or a (start, end) pair, finite and >= 0, got {sp * 60} rpm",
                              parameter="speed")
    n0, n1 = (sp[0], sp[0]) if sp.size == 1 else (sp[0], sp[1])
    amp = np.atleast_1d(np.asarray(te_amp_m, dtype=float))
    h = np.arange(1, amp.size + 1) if harmonics is None else np.atleast_1d(np.asarray(harmonics, dtype=int))
    ph = np.zeros(amp.size) if te_phase_rad is None else np.atleast_1d(np.asarray(te_phase_rad, dtype=float))
    if not (h.size == amp.size == ph.size):
        raise PlantInputError(f"te_amp_m, harmonics and te_phase_rad must have the same length ({amp.size}, {h.size}, {ph.size})")
    if not (np.all(np.isfinite(amp)) and np.all(np.isfinite(ph))) or np.any(h < 1):
        raise PlantInputError("te_amp_m and te_phase_rad must be finite and harmonics >= 1")
    n = int(round(dur * fs))
    t = np.arange(n) / fs
    shaft_phase = 2.0 * np.pi * (n0 * t + 0.5 * (n1 - n0) * t * t / dur)
    speed = n0 + (n1 - n0) * t / dur
    mesh_phase = teeth * shaft_phase
    te = np.zeros(n)
    for hk, ak, pk in zip(h, amp, ph):
        te += ak * np.cos(hk * mesh_phase + pk)
    return MeshExcitation(fs_hz=fs, t_s=t, shaft_phase_rad=shaft_phase, mesh_phase_rad=mesh_phase,
                          mesh_hz=teeth * speed, te_m=te, harmonics=h, te_amp_m=amp, te_phase_rad=ph,
                          teeth=teeth)


def tacho_phase(exc: MeshExcitation, offset_rad: float = 0.0) -> np.ndarray:
    """Tachometer shaft phase [rad] (one pulse per revolution, ideal interpolation), plus an offset.
    The reference generator uses ``teeth * h * tacho_phase`` for harmonic h."""
    return exc.shaft_phase_rad + float(offset_rad)


def reference_signals(exc: MeshExcitation, harmonics, offset_rad: float = 0.0) -> tuple:
    """(cos, sin) arrays of shape (H, N): cos(h z phi_s), sin(h z phi_s) from the tachometer phase."""
    ph = exc.teeth * tacho_phase(exc, offset_rad)
    h = np.atleast_1d(np.asarray(harmonics, dtype=float))[:, None]
    return np.cos(h * ph[None, :]), np.sin(h * ph[None, :])


def white_noise(n: int, rms: float, seed, channels: int | None = None) -> np.ndarray:
    """Seeded Gaussian white noise of the given ``rms`` (same unit as the signal it perturbs).
    ``seed`` is anything ``numpy.random.default_rng`` accepts. Shape (n,) or (channels, n)."""
    rng = np.random.default_rng(seed)
    shape = (int(n),) if channels is None else (int(channels), int(n))
    return float(rms) * rng.standard_normal(shape)


def noise_rms_for_snr(signal_power: float, snr_db: float) -> float:
    """RMS of a noise with power ``signal_power / 10^(snr_db/10)``; snr_db = inf gives 0."""
    snr_db = float(snr_db)
    if np.isnan(snr_db):
        raise PlantInputError("snr_db must be a number or inf, got NaN", parameter="snr_db")
    if snr_db == np.inf:
        return 0.0
    return float(np.sqrt(float(signal_power) / 10.0 ** (snr_db / 10.0)))


def noise_at_snr(signal_power: float, snr_db: float, n: int, seed, channels: int | None = None) -> np.ndarray:
    """Seeded white noise at ``snr_db`` [dB] below ``signal_power`` (inf = all zeros)."""
    return white_noise(n, noise_rms_for_snr(signal_power, snr_db), seed, channels)


def stepped_excitation(exc: MeshExcitation, t_step_s: float, mesh_hz_after: float) -> MeshExcitation:
    """``exc`` (a constant speed) with the mesh frequency stepping to ``mesh_hz_after`` [Hz] at the sample
    nearest ``t_step_s`` [s], the phase continuous there: phi(t) = phi(t_s) + 2 pi f_1 (t - t_s) after it.
    The TE is recomputed from the new phase."""
    if not exc.constant_speed:
        raise PlantInputError("a mesh-frequency step starts from a constant speed", parameter="speed")
    f1 = _finite_pos("mesh_hz_after", mesh_hz_after)
    n_s = int(round(float(t_step_s) * exc.fs_hz))
    if not 0 < n_s < exc.n_samples:
        raise PlantInputError(f"t_step_s must lie inside the run (0, {exc.n_samples / exc.fs_hz:g}) s, got {t_step_s}",
                              parameter="t_step_s")
    t = exc.t_s
    shaft = exc.shaft_phase_rad.copy()
    shaft[n_s:] = shaft[n_s] + 2.0 * np.pi * f1 / exc.teeth * (t[n_s:] - t[n_s])
    mesh_hz = np.asarray(exc.mesh_hz, dtype=float).copy()
    mesh_hz[n_s:] = f1
    mesh_phase = exc.teeth * shaft
    te = np.zeros(exc.n_samples)
    for hk, ak, pk in zip(exc.harmonics, exc.te_amp_m, exc.te_phase_rad):
        te += ak * np.cos(hk * mesh_phase + pk)
    return MeshExcitation(fs_hz=exc.fs_hz, t_s=t, shaft_phase_rad=shaft, mesh_phase_rad=mesh_phase, mesh_hz=mesh_hz,
                          te_m=te, harmonics=exc.harmonics, te_amp_m=exc.te_amp_m, te_phase_rad=exc.te_phase_rad,
                          teeth=exc.teeth)
