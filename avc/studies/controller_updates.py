"""The weight updates a controller-benchmark variant can name (:data:`UPDATES`, keyed by ``Variant.update``):
how a run is asked for, the bound its ``mu_fraction`` is taken of, and the theory of its cells and of its
robustness edge (:mod:`avc.studies.controllers`; the closed forms in :mod:`avc.studies.controller_theory`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from avc.studies import controller_theory as theory


def _fxlms_theory(rl, s, shat, mu, variant, condition, leak, dc, f_hz) -> dict:
    """The mean-weight recursion's time constants and the leak's closed form for one cell at mesh frequency
    ``f_hz`` [Hz]; the exact loop with the leak (notch poles at (1 - mu beta) e^{+-jw})."""
    from avc.engine.arrays import loop_arrays

    fs = rl.plant.fs_hz
    mu_eff = theory.effective_mu(mu, variant.normalized, float(np.sum(np.abs(shat) ** 2)))
    arrays = loop_arrays(rl.plant, rl.displacement_outputs)
    om = 2 * np.pi * np.arange(1, variant.harmonics + 1) * float(f_hz) / fs
    out = {}
    siso = s.shape[:2] == (1, 1)
    radius = theory.loop_poles(arrays, om, shat, mu_eff, dc, 1.0 - mu * leak)[1]
    if siso:
        a = theory.effective_a(mu_eff, abs(s[0, 0, 0]), abs(shat[0, 0, 0]))
        phi = math.degrees(float(np.angle(s[0, 0, 0] / shat[0, 0, 0])))
        pred = theory.decay_prediction(a, phi, fs, radius, mu_beta=mu * leak)
        out.update(tau_small_mu_s=pred.tau_small_mu_s, tau_eigen_s=pred.tau_eigen_s)
        if math.isfinite(condition.snr_err_db) and leak == 0.0:
            out["misadjustment_theory"] = theory.misadjustment(a, phi)
        if leak > 0:
            # beta acts against mu_eff: in the normalised update the leak factor is 1 - mu_bar beta
            out["attenuation_theory_db"] = theory.leak_attenuation_db(leak * mu / mu_eff, s[0, 0, 0], shat[0, 0, 0])
    elif radius is not None and radius < 1:
        out["tau_eigen_s"] = -1.0 / math.log(radius) / fs
    return out


def _modified_theory(rl, s, shat, mu, variant, condition, leak, dc, f_hz) -> dict:
    """The modified update's time constants for one cell (one actuator and one sensor, no leak): the small-mu
    rate a cos(phi) (the same first order as FxLMS: the delayed (S - Shat) * u and the undelayed w . r_hat add
    up to S W at the line), the adaptation pole of the exact loop
    (:func:`avc.studies.controller_theory.modified_loop_poles`; None where that loop is unstable) and the model's
    start-up transient ``tau_path_s``."""
    from avc.engine.arrays import loop_arrays
    from avc.engine.modified import line_factor, model_length
    from avc.engine.paths import impulse_responses

    if s.shape[:2] != (1, 1) or leak != 0.0:
        return {}
    fs = rl.plant.fs_hz
    mu_eff = theory.effective_mu(mu, variant.normalized, float(np.sum(np.abs(shat) ** 2)))
    arrays = loop_arrays(rl.plant, rl.displacement_outputs)
    om = 2 * np.pi * np.arange(1, variant.harmonics + 1) * float(f_hz) / fs
    factor = line_factor(shat[0, 0] / s[0, 0], om) if condition.perturbs_model else [1.0]
    radius, adapt = theory.modified_loop_poles(arrays, om, shat[0, 0], factor, mu_eff, dc)
    a = theory.effective_a(mu_eff, abs(s[0, 0, 0]), abs(shat[0, 0, 0]))
    phi = math.degrees(float(np.angle(s[0, 0, 0] / shat[0, 0, 0])))
    pred = theory.decay_prediction(a, phi, fs, adapt if radius < 1.0 else None)
    ir = impulse_responses(rl.plant, model_length(rl.plant, dc), dc)[0, 0]
    tail = theory.tail_time_constant(np.convolve(factor, ir)[:len(ir)])
    return dict(tau_small_mu_s=pred.tau_small_mu_s, tau_eigen_s=pred.tau_eigen_s,
                tau_path_s=None if tail is None else tail / fs)


def _fxlms_edge_theory(arrays, om, s, mu_eff, dc, leak_factor=1.0):
    def radius(phi):
        return theory.loop_radius(arrays, om, s * np.exp(-1j * math.radians(phi)), mu_eff, dc, leak_factor)
    return theory.loop_edge_deg(radius, 0.0, 180.0, 0.05)


def _modified_edge_theory(arrays, om, s, mu_eff, dc, leak_factor=1.0):
    if s.shape[:2] != (1, 1) or len(om) != 1 or leak_factor != 1.0:
        return None
    return theory.modified_edge_deg(arrays, float(om[0]), s[0, 0, 0], mu_eff, dc)


@dataclass(frozen=True)
class Update:
    """A weight update a variant can name (:data:`UPDATES`): ``run_kw``, the keywords of
    :func:`avc.studies.fxlms.fxlms_case` that select it; ``bound``, the bound its ``mu_fraction`` is taken of, in
    words; ``theory`` (cell -> the theory fields of :class:`BenchmarkCell`) and ``edge_theory`` (the exact loop's
    robustness edge [deg], given the leak factor 1 - mu beta); ``edge_centred``: the edge search brackets 60 deg
    around that theory edge instead of
    the 60..120 deg of the 90 deg rule (an update whose edge lies far from it)."""

    name: str
    run_kw: MappingProxyType
    bound: str
    theory: object
    edge_theory: object
    edge_centred: bool = False


#: the weight updates, by name: add an :class:`Update` here to give variants a new one
UPDATES = {
    "fxlms": Update("fxlms", MappingProxyType({}), "the exact narrowband bound of the FxLMS loop (closed-loop poles)",
                    _fxlms_theory, _fxlms_edge_theory),
    "modified": Update("modified", MappingProxyType({"modified": True}),
                       "2 / sum |Shat|^2, the LMS bound of the modified update with the exact model",
                       _modified_theory, _modified_edge_theory, edge_centred=True),
}
