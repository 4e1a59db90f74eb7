"""Broadband FIR FxLMS on the geared rotor: a transmission error with a random part beside the mesh lines,
and a reference that is the TE itself, its random part alone, or the acceleration at a rotor DOF.

A reference sensor on the structure also hears the actuators, which would turn feedforward into feedback.
The actuators' contribution is removed with a model of that path (feedback neutralisation); with the
exact model it is removed exactly, so the neutralised reference is the sensor's response to the TE alone,
computed here before the loop (the open-loop response of that output), and the limits of
:mod:`avc.engine.limits` are those of the reference without control.

Units: TE [m], accelerations [m/s^2], frequencies [Hz], times [s].
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from avc import checks
from avc.errors import InputError

REFERENCES = ("te", "noise")       # or a rotor DOF name: its acceleration, neutralised


@dataclass(frozen=True, eq=False)
class BroadbandCase:
    """One broadband rotor run (:func:`broadband_case`): ``run`` the :class:`avc.FxLMSRun` (its ``limits``
    the figures), the reference used (``reference``: "te", "noise" or a DOF name), how the reference was
    neutralised (``neutralisation``), the random TE's RMS ``te_random_rms_m`` [m] and band
    ``te_band_hz`` [Hz], the mesh frequency ``mesh_hz`` of the lines beside it, and the TE and reference
    samples ``te_m`` [m] and ``reference_samples`` (the reference's unit) the loop ran on."""

    run: object
    concept: str
    reference: str
    neutralisation: str
    te_random_rms_m: float
    te_band_hz: tuple
    mesh_hz: float
    te_m: np.ndarray = field(repr=False, default=None)
    reference_samples: np.ndarray = field(repr=False, default=None)

    def to_dict(self) -> dict:
        return {"concept": self.concept, "reference": self.reference, "neutralisation": self.neutralisation,
                "te_random_rms_m": self.te_random_rms_m, "te_band_hz": list(self.te_band_hz),
                "mesh_hz": self.mesh_hz, **self.run.to_dict()}


def random_te(n: int, fs_hz: float, rms_m: float, band_hz, seed: int) -> np.ndarray:
    """(n,) a seeded band-limited random TE [m]: white Gaussian noise through a 4th-order Butterworth
    band-pass ``band_hz`` (zero phase), scaled to ``rms_m`` exactly over the record."""
    from scipy import signal

    w = np.random.default_rng(np.random.SeedSequence([int(seed), 23])).standard_normal(n)
    lo, hi = band_hz
    sos = signal.butter(4, [lo, min(hi, 0.45 * fs_hz)], btype="bandpass", fs=fs_hz, output="sos")
    x = signal.sosfiltfilt(sos, w)
    return x * (rms_m / max(float(np.sqrt(np.mean(x ** 2))), 1e-300))


def broadband_case(scn, concept: str, *, reference: str = "te", te_random_rms_m: float = 1e-7,
                   te_band_hz=(50.0, 2000.0), mesh_hz: float = 300.0, lines: bool = True, duration_s: float = 2.0,
                   taps: int = 32, mu=None, mu_fraction=None, normalized: bool = False, leak=0.0,
                   snr_ref_db: float = math.inf, snr_err_db: float = math.inf, band_hz=None,
                   seed: int = 0, allow_large: bool = False) -> BroadbandCase:
    """Broadband FIR FxLMS on the rotor (``scn``, ``concept``) with a random TE.

    Parameters
    ----------
    reference : str
        "te" (the TE samples), "noise" (the TE's random part alone: the lines are not in the reference),
        or a rotor DOF name (e.g. "dvn4.uz"): its acceleration, the actuators' contribution removed by the
        exact path model.
    te_random_rms_m, te_band_hz : float, (float, float)
        The random TE's RMS [m] and band [Hz] (seeded by ``seed``).
    mesh_hz, lines : float, bool
        The scenario's TE harmonics at ``mesh_hz`` [Hz] beside the random part (sampled), or not.
    snr_ref_db, snr_err_db : float
        White noise on the reference at this SNR re its power [dB], and on the error sensor re the
        uncontrolled error's power (inf: none).
    taps, mu, mu_fraction, normalized, leak, band_hz, allow_large, duration_s
        As :func:`avc.fxlms` (``band_hz`` the band of the band figures); the run's length [s].
    """
    from avc.api import fxlms
    from avc.engine.broadband import open_loop_error
    from avc.engine.rotor import check_scenario, rotor_plant

    check_scenario(scn)
    fs = float(scn.time.fs_hz)
    duration_s = checks.number(duration_s, "duration_s", 0.0, lo_open=True, unit="s")
    te_random_rms_m = checks.number(te_random_rms_m, "te_random_rms_m", 0.0, unit="m")
    band = checks.real_array(te_band_hz, "te_band_hz", (1,))
    if band.shape != (2,) or not 0.0 < band[0] < band[1] < fs / 2:
        raise InputError(f"te_band_hz: a pair (lo, hi) [Hz] with 0 < lo < hi < fs/2 = {fs / 2:g}, got {te_band_hz!r}",
                         parameter="te_band_hz")
    if not isinstance(reference, str) or not reference:
        raise InputError(f"reference: 'te', 'noise' or a rotor DOF name, got {reference!r}", parameter="reference")
    snr_ref_db = checks.snr_db(snr_ref_db, "snr_ref_db")
    n = int(round(duration_s * fs))
    rand = random_te(n, fs, te_random_rms_m, tuple(band), seed)
    te = rand.copy()
    if lines:
        t = np.arange(n) / fs
        ph = list(np.deg2rad(scn.time.te_phases_deg))
        for h, a in enumerate(scn.time.te_harmonics_m, start=1):
            te += a * np.cos(2 * np.pi * h * mesh_hz * t + (ph[h - 1] if h - 1 < len(ph) else 0.0))
    plant = rotor_plant(scn, concept)
    if reference == "te":
        x, how = te, "none (the TE is measured directly)"
    elif reference == "noise":
        x, how = rand, "none (the TE's random part, measured directly)"
    else:
        try:
            sp = rotor_plant(scn, concept, sensors=("housing", reference))
        except InputError as e:
            raise InputError(str(e).replace("sensors", "reference", 1), parameter="reference") from e
        # exact neutralisation: the sensor minus the exact model of the actuators' path to it is its
        # response to the TE alone, the open-loop output (computed before the loop)
        x = open_loop_error(sp.select(error_outputs=[f"{reference}_acc"]), te[:, None])[:, 0]
        how = "exact (the actuators' contribution removed by the exact path model)"
    if snr_ref_db < math.inf:
        p_x = float(np.mean(x ** 2))
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 29]))
        x = x + math.sqrt(p_x * 10 ** (-snr_ref_db / 10)) * rng.standard_normal(n)
    run = fxlms(plant, reference=x, disturbance=te, form="fir", taps=taps, mu=mu, mu_fraction=mu_fraction,
                normalized=normalized, leak=leak, band_hz=band_hz, snr_err_db=snr_err_db, seed=seed,
                allow_large=allow_large)
    return BroadbandCase(run=run, concept=concept, reference=reference, neutralisation=how,
                         te_random_rms_m=float(te_random_rms_m), te_band_hz=(float(band[0]), float(band[1])),
                         mesh_hz=float(mesh_hz), te_m=te, reference_samples=x)
