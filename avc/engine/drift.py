"""A rotor whose stiffness drifts during a run: the physical plant changes, the controller's model does not.

:class:`StiffnessDrift` scales one stiffness of the rotor (``rotor.bearing_k_n_per_m``, the mesh stiffness
``rotor.mesh_k_n_per_m``, ...) by (1 + x): a step at ``t_start_s``, or a linear drift to ``t_end_s`` as
``segments`` steps (each stretch at the drift's mid-stretch value, then 1 + x from ``t_end_s`` on: a
staircase that converges to the linear drift as the segments refine). :func:`rotor_changes` gives the
plants that take over (:class:`avc.engine.arrays.PlantChange`) with the state map across each change.

The state map. Only the stiffness changes, the mass does not, so the physical displacement x = Phi q and
velocity stay continuous across a change. With mass-normalised modes (Phi^T M Phi = I), q_new = Phi_new^T M x
= Phi_new^T M Phi_old q_old, and the same for q'. For a complete basis this is exact and orthogonal (the
kinetic energy q'^T q' / 2 is kept; the potential energy jumps by x^T dK x / 2); for a truncated one it is the
M-orthogonal projection of the old state onto the kept new modes. The blocks of the rotor's plant are [q, q']
per kept mode (plant.realize.from_discrete_modal), so the map on the kernel's state [s0; s1] is
blockdiag(P, P), P = Phi_new^T M Phi_old over the kept modes.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

from avc import checks
from avc.errors import InputError

#: the rotor stiffnesses a drift may scale (RotorParams fields)
DRIFT_PARAMETERS = ("bearing_k_n_per_m", "mesh_k_n_per_m", "bearing_tilt_k_nm_per_rad")


@dataclass(frozen=True)
class StiffnessDrift:
    """``parameter`` (one of DRIFT_PARAMETERS) times (1 + ``fraction``): a step at ``t_start_s`` [s]
    (``t_end_s`` None), or a linear drift from ``t_start_s`` to ``t_end_s`` [s] made of ``segments`` steps."""

    parameter: str
    fraction: float
    t_start_s: float
    t_end_s: float | None = None
    segments: int = 1

    def schedule(self, fs_hz: float, n_samples: int) -> list:
        """[(sample, scale)]: from each sample on the stiffness is scale x nominal."""
        n0 = int(round(self.t_start_s * fs_hz))
        x = float(self.fraction)
        if self.t_end_s is None or self.t_end_s == self.t_start_s:
            return [(n0, 1.0 + x)]
        n1 = int(round(self.t_end_s * fs_hz))
        m = int(self.segments)
        out = [(n0 + int(round(k * (n1 - n0) / m)), 1.0 + x * (k + 0.5) / m) for k in range(m)]
        out.append((n1, 1.0 + x))
        return [(n, s) for n, s in out if n < n_samples]


def check_drift(drift, duration_s: float) -> StiffnessDrift:
    """``drift`` validated against a run of ``duration_s`` [s] (InputError naming ``drift``)."""
    if not isinstance(drift, StiffnessDrift):
        raise InputError(f"drift: expected a StiffnessDrift, got {type(drift).__name__}", parameter="drift")
    checks.choice(drift.parameter, "drift", DRIFT_PARAMETERS)
    checks.number(drift.fraction, "drift", -0.9, 10.0, unit="(fraction of the nominal stiffness)")
    checks.number(drift.t_start_s, "drift", 0.0, duration_s, lo_open=True, hi_open=True, unit="s")
    if drift.t_end_s is not None:
        checks.number(drift.t_end_s, "drift", drift.t_start_s, duration_s, unit="s")
    checks.count(drift.segments, "drift", 1, 10000)
    return drift


@functools.lru_cache(maxsize=16)
def _modes(rotor, concept2: bool, cutoff_hz):
    """(M, Phi of the kept modes) of one rotor (the modes plant.rotor.modal_plant and discretize keep)."""
    from plant.rotor import build_rotor, rotor_modes

    model = build_rotor(rotor, concept2=concept2)
    ms = rotor_modes(model)
    keep = np.ones(ms.omega_rad_s.shape[0], bool) if cutoff_hz is None else ms.omega_rad_s < 2 * np.pi * cutoff_hz
    return model.M, ms.phi[:, keep]


def modal_transfer(M, phi_old, phi_new) -> np.ndarray:
    """(2 n_new, 2 n_old) the map of the modal state [q; q'] that keeps the physical displacement and velocity:
    blockdiag(P, P), P = Phi_new^T M Phi_old (mass-normalised modes)."""
    P = phi_new.T @ M @ phi_old
    z = np.zeros_like(P)
    return np.block([[P, z], [z, P]])


def rotor_changes(scn, rl, drift: StiffnessDrift) -> tuple:
    """The plants of ``rl`` (a :class:`avc.engine.rotor.RotorLoop`) under ``drift``, as
    :class:`avc.engine.arrays.PlantChange` records with the state map from the plant before each."""
    from avc.engine.arrays import PlantChange
    from avc.engine.rotor import _rotor_parts

    fs = float(scn.time.fs_hz)
    cut = scn.time.truncate_above_hz if scn.time.truncate_above_hz > 0 else None
    n_samples = rl.drive.n_samples
    nominal = float(getattr(scn.rotor, drift.parameter))
    c2 = rl.concepts[0] == "c2"
    M, phi_prev = _modes(scn.rotor, c2, cut)
    out = []
    for n, scale in drift.schedule(fs, n_samples):
        params = replace(scn.rotor, **{drift.parameter: nominal * scale})
        plant = _rotor_parts(params, rl.concepts, rl.variant, rl.sensors, fs, cut)[2]
        M_k, phi_k = _modes(params, c2, cut)
        if phi_k.shape[1] != phi_prev.shape[1]:
            raise InputError(f"drift: at x{scale:.4g} the truncation (time.truncate_above_hz) keeps {phi_k.shape[1]} "
                             f"modes, not {phi_prev.shape[1]}; give a cut away from the modes or 0",
                             parameter="drift")
        out.append(PlantChange(at=int(n), plant=plant, transfer=modal_transfer(M, phi_prev, phi_k)))
        phi_prev = phi_k
    return tuple(out)
