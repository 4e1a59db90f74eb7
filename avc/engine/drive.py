"""What drives a closed-loop run: the disturbance and the reference, as the loop sees them.

A :class:`Drive` is plant-independent: the disturbance samples of each disturbance input (used in the
direct feedthrough, and as ZOH state input unless the input carries exact tones), the exact tones,
and the reference phase phi(n) (the narrowband references are cos/sin(h phi), the FIR reference is
sum_h cos(h phi) unless samples are given). :func:`mesh_drive` builds it from the gear mesh
excitation (the TE as exact tones at the tachometer phase); :func:`array_drive` from user arrays.

Units: SI; phase in rad; base frequency in Hz (the frequency of order 1).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from avc.engine.arrays import Tone
from avc.errors import InputError

RAMP_TOL = 1e-13   # Drive.phase_step: the largest deviation from a ramp, relative to max |phi|, that is round-off


@dataclass(frozen=True, eq=False)
class Drive:
    """Disturbance and reference of one run, N samples at ``fs_hz``.

    * ``d`` (N, nd): samples of each disturbance input (input units);
    * ``tones``: exact continuous tones on disturbance inputs (:class:`avc.engine.arrays.Tone`);
    * ``phase_rad`` (N,): reference phase; ``base_hz`` (N,): its instantaneous frequency / (2 pi) [Hz];
    * ``xref`` (N,) or None: FIR reference samples (None: sum_h cos(h phi) of the controlled harmonics);
    * ``line_amplitude``: order -> disturbance amplitude at that line (the TE harmonics), used to
      refuse controlling a line that carries nothing; None: not known (user arrays).
    """

    fs_hz: float
    d: np.ndarray
    phase_rad: np.ndarray
    base_hz: np.ndarray
    tones: tuple = ()
    xref: np.ndarray | None = None
    line_amplitude: dict | None = None
    label: str = ""
    constant_hz: float | None = None   # the base frequency when it is known to be constant (else None)
    d_absmax: np.ndarray | None = None  # (nd,) max |d| of each disturbance channel, when already known

    def d_peak(self) -> np.ndarray:
        """(nd,) max |d| of each disturbance channel."""
        return self.d_absmax if self.d_absmax is not None else channel_peaks(self.d)

    @property
    def n_samples(self) -> int:
        return int(self.phase_rad.shape[0])

    @property
    def constant_speed(self) -> bool:
        if self.constant_hz is not None:
            return True
        return bool(np.all(self.base_hz == self.base_hz[0]))

    def phase_step(self) -> float:
        """phi(n + 1) - phi(n) [rad] where the reference phase is a ramp to round-off (a constant speed: the
        loop then rotates the tones' cos/sin, LoopSettings.phase_step), else 0.0."""
        ph = self.phase_rad
        N = ph.shape[0]
        if N < 2 or not self.constant_speed:
            return 0.0
        step = float(ph[-1] - ph[0]) / (N - 1)
        dev = float(np.max(np.abs(ph - (ph[0] + step * np.arange(N)))))
        return step if dev <= RAMP_TOL * max(1.0, float(np.max(np.abs(ph)))) else 0.0

    @property
    def t_s(self) -> np.ndarray:
        return np.arange(self.n_samples) / self.fs_hz

    def check_lines(self, harmonics) -> None:
        """Refuse a controlled harmonic that carries no disturbance: at/above fs/2, or (when known)
        zero amplitude there."""
        f_top = float(self.constant_hz if self.constant_hz is not None else np.max(self.base_hz))
        for h in harmonics:
            if h * f_top >= self.fs_hz / 2:
                raise InputError(f"harmonic {h:g}: {h:g} x {f_top:.6g} Hz = {h * f_top:.6g} Hz is at or above "
                                 f"fs/2 = {self.fs_hz / 2:.6g} Hz; the sampled loop cannot see that line "
                                 "(lower the harmonics or the frequency)")
            if self.line_amplitude is not None and self.line_amplitude.get(int(h), 0.0) == 0.0:
                raise InputError(f"harmonic {h:g}: the transmission error has no component there "
                                 f"(time.te_harmonics_m gives {self.line_amplitude.get(int(h), 0.0):g} m), so the "
                                 "line carries no disturbance to control; control only harmonics the TE excites")


def mesh_drive(exc, te_input="te") -> Drive:
    """The gear mesh excitation (:class:`plant.excitation.MeshExcitation`) as a Drive: the TE samples on
    ``te_input`` plus its harmonics as exact tones at the mesh phase teeth x shaft angle."""
    tones = tuple(Tone(te_input, float(h), complex(a * np.exp(1j * ph)))
                  for h, a, ph in zip(exc.harmonics, exc.te_amp_m, exc.te_phase_rad))
    return Drive(fs_hz=float(exc.fs_hz), d=np.ascontiguousarray(np.asarray(exc.te_m, dtype=float)[:, None]),
                 phase_rad=np.ascontiguousarray(exc.teeth * exc.shaft_phase_rad),
                 base_hz=np.asarray(exc.mesh_hz, dtype=float), tones=tones,
                 line_amplitude={int(h): float(a) for h, a in zip(exc.harmonics, exc.te_amp_m)},
                 label="gear mesh (TE)")


def channel_peaks(d) -> np.ndarray:
    """(nd,) max |d[:, m]| of an (N, nd) array, from its max and min (no |d| temporary); NaN where a
    channel holds a NaN, inf where it holds an inf."""
    if not len(d):
        return np.zeros(d.shape[1])
    if d.shape[1] == 1:          # (a flat reduction: faster than along axis 0 of a column)
        d = d.ravel()
    return np.atleast_1d(np.maximum(d.max(axis=0), -d.min(axis=0)))


def check_finite(drive) -> None:
    """InputError naming the disturbance if a sample of ``drive.d`` is not finite."""
    if not all(math.isfinite(x) for x in drive.d_peak().tolist()):     # (max/min propagate NaN and inf)
        raise InputError("disturbance: every sample must be finite", parameter="disturbance")


def array_drive(fs_hz, disturbance=None, reference=None, n_disturbance=1, base_hz: float = 1.0,
                check_samples: bool = True) -> Drive:
    """A Drive from user arrays: ``disturbance`` (N,) or (N, nd) samples entering the plant's
    disturbance inputs (held over each sample), ``reference`` (N,) FIR reference samples; the
    reference phase 2 pi base_hz n / fs at the constant base frequency ``base_hz`` [Hz] (default 1 Hz:
    the harmonic orders are then the line frequencies in Hz). ``check_samples=False`` leaves the
    disturbance's finiteness and peaks to the closed loop (:func:`check_finite`, or the kernel's
    causal guard, which reads every sample anyway)."""
    fs = float(fs_hz)
    n = None
    d = None
    if disturbance is not None:
        d = np.asarray(disturbance, dtype=float)
        if d.ndim == 1:
            d = d[:, None]
        if d.ndim != 2 or d.shape[1] != n_disturbance:
            raise InputError(f"disturbance: expected shape (N,) or (N, {n_disturbance}) for the plant's "
                             f"{n_disturbance} disturbance input(s), got {np.shape(disturbance)}",
                             parameter="disturbance")
        d_absmax = channel_peaks(d) if check_samples else None
        n = d.shape[0]
    x = None
    if reference is not None:
        x = np.ascontiguousarray(np.asarray(reference, dtype=float))
        if x.ndim != 1 or not np.all(np.isfinite(x)):
            raise InputError(f"reference: expected a finite 1-D array, got shape {np.shape(reference)}",
                             parameter="reference")
        if n is not None and x.shape[0] != n:
            raise InputError(f"reference: {x.shape[0]} samples, the disturbance has {n}", parameter="reference")
        n = x.shape[0]
    if n is None:
        raise InputError("give the disturbance (and for the FIR form the reference) as arrays")
    if d is None:
        d = np.zeros((n, n_disturbance))
        d_absmax = np.zeros(n_disturbance)
    if n < 2:
        raise InputError(f"the run needs at least 2 samples, got {n}")
    phase, base = _constant_phase(n, float(base_hz), fs)
    drive = Drive(fs_hz=fs, d=np.ascontiguousarray(d), phase_rad=phase, xref=x, label="user arrays",
                  base_hz=base, constant_hz=float(base_hz), d_absmax=d_absmax)
    if check_samples:
        check_finite(drive)
    return drive


@functools.lru_cache(maxsize=8)
def _constant_phase(n: int, base_hz: float, fs: float):
    """(phase, base): the reference phase 2 pi base_hz k / fs, k = 0..n-1, and base_hz as an (n,) view,
    kept for the last few (n, base_hz, fs): a library user runs the same length again and again, and a
    fresh 2 s phase costs more than the rest of the set-up (its pages are new). Never written to: the
    loop only reads it, and a Drive is frozen."""
    phase = np.arange(n, dtype=float)
    phase *= 2.0 * math.pi * base_hz / fs       # order h of this phase: the line h base_hz
    return phase, np.broadcast_to(base_hz, (n,))
