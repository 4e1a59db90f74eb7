"""The internal-resonance absorber mounted on the driven gear of the FE rotor (docs/rotor.rst).

The absorber mass m_a sits at radius r_a on the driven gear: m_a adds to the gear's translational
mass and m_a r_a^2 to its polar inertia (the linear part, in M); its radial sliding x couples
nonlinearly to the gear rotation theta_g (Coriolis and centrifugal terms of docs/absorber.rst (Eq. 2)).
It is tuned to a target rotor mode: k_a = m_a w_t^2, c_a = 2 xi_a m_a w_t.
The rigid-body roll carries the spin (gear speed Omega_g = 2 pi f_m / z_g), so the kinetic energy is
the exact Lagrangian one and energy is conserved without damping and forcing.

Modes above ``cutoff_hz`` (default 25 kHz, 3.6x the mesh mode) are dropped from the time
integration; their static contribution to the housing displacement is added back. SI units inside.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from plant import _absorber_rotor_kernels as kern
from plant.modal import ModalSolution
from plant.rotor import RotorModel, RotorParams, build_rotor, energy_fractions, mode_labels, rotor_modes
from plant.errors import PlantInputError

TARGETS = ("mesh", "torsion")


@dataclass(frozen=True)
class RotorAbsorber:
    """The rotor (with the absorber's mass included) in modal form, plus the absorber constants."""

    model: RotorModel
    modes: ModalSolution        # all modes of the rotor with the absorber's mass
    keep: np.ndarray            # indices of the modes kept in the time integration
    target_index: int           # index of the target mode in ``modes``
    target_label: str
    mass_kg: float
    radius_m: float
    k_n_per_m: float
    c_n_s_per_m: float
    damping_ratio: float
    cutoff_hz: float

    @property
    def target_f_hz(self) -> float:
        return float(self.modes.f_hz[self.target_index])

    @property
    def phi_g(self) -> np.ndarray:
        return self.modes.phi[self.model.dof["gear_theta"], self.keep]

    @property
    def phi_h(self) -> np.ndarray:
        return self.modes.phi[self.model.dof["housing"], self.keep]

    @property
    def b_te(self) -> np.ndarray:
        return self.modes.phi[:, self.keep].T @ self.model.te_force

    @property
    def static_housing_per_te(self) -> float:
        """Housing displacement per metre of TE from the dropped modes (static correction), m/m."""
        drop = np.setdiff1d(np.arange(len(self.modes.omega_rad_s)), self.keep)
        ph = self.modes.phi[self.model.dof["housing"], drop]
        b = self.modes.phi[:, drop].T @ self.model.te_force
        return float(np.sum(ph * b / self.modes.omega_rad_s[drop] ** 2))


def add_point_mass_on_gear(model: RotorModel, mass_kg: float, radius_m: float) -> RotorModel:
    """The locked absorber as a point mass: m on the gear u_z, m r^2 on the gear polar inertia."""
    M = model.M.copy()
    M[model.dof["gear_uz"], model.dof["gear_uz"]] += mass_kg
    M[model.dof["gear_theta"], model.dof["gear_theta"]] += mass_kg * radius_m ** 2
    return replace(model, M=M)


def find_target_mode(model: RotorModel, ms: ModalSolution, target: str) -> int:
    """Index of the mesh mode (most mesh strain energy) or the gear-pair torsion mode (150-260 Hz)."""
    if target == "mesh":
        fr = energy_fractions(model, ms.phi)["mesh strain"]
        return int(np.argmax(fr))
    if target == "torsion":
        labels = mode_labels(model, ms)
        cand = [i for i, lab in enumerate(labels) if lab.startswith("torsion, gear pair")]
        return int(min(cand, key=lambda i: ms.omega_rad_s[i]))
    raise PlantInputError(f"target_mode must be one of {', '.join(TARGETS)}, got {target!r}", parameter="target_mode")


def build_rotor_absorber(params: RotorParams = RotorParams(), mass_kg: float = 0.02, radius_m: float = 0.03,
                         damping_ratio: float = 0.007, target: str = "mesh",
                         cutoff_hz: float = 25e3) -> RotorAbsorber:
    """Rotor + absorber: the absorber is tuned to the target mode of the rotor that carries its mass."""
    if mass_kg < 0 or radius_m <= 0 or damping_ratio < 0:
        raise PlantInputError("absorber mass >= 0, radius > 0 and damping ratio >= 0 are required")
    model = add_point_mass_on_gear(build_rotor(params), mass_kg, radius_m)
    ms = rotor_modes(model)      # with housing mounts, their damping on the housing modes
    ti = find_target_mode(model, ms, target)
    if not ms.f_hz[ti] < cutoff_hz:
        raise PlantInputError(f"cutoff_hz ({cutoff_hz:g}) must lie above the target mode ({ms.f_hz[ti]:.0f} Hz)")
    keep = np.flatnonzero(ms.f_hz < cutoff_hz)
    wt = ms.omega_rad_s[ti]
    return RotorAbsorber(model=model, modes=ms, keep=keep, target_index=ti,
                         target_label=mode_labels(model, ms)[ti], mass_kg=mass_kg, radius_m=radius_m,
                         k_n_per_m=mass_kg * wt ** 2, c_n_s_per_m=2 * damping_ratio * mass_kg * wt,
                         damping_ratio=damping_ratio, cutoff_hz=cutoff_hz)


class RotorAbsorberState(NamedTuple):
    """The state of rotor + absorber (SI): modal q (n,) and q' (n,) of the kept modes, absorber x [m], x' [m/s]."""

    q: np.ndarray
    qd: np.ndarray
    x: float
    xd: float


@dataclass(frozen=True)
class RotorAbsorberRun:
    """Time histories (SI): t [s], housing displacement [m] and acceleration [m/s^2], absorber x [m],
    gear rate [rad/s], absorber torque on the gear [N m]; the step h [s] and the final state (a
    :class:`RotorAbsorberState`)."""

    t_s: np.ndarray
    housing_m: np.ndarray
    housing_accel_m_s2: np.ndarray
    x_m: np.ndarray
    gear_rate_rad_s: np.ndarray
    torque_nm: np.ndarray
    h_s: float
    locked: bool
    final_state: RotorAbsorberState


def steady_initial_state(ra: RotorAbsorber, mesh_w_rad_s: float, amps, phases_rad):
    """Modal state of the linear steady response to e(t) = sum amp_h cos(h w t + ph_h) at t = 0."""
    w = ra.modes.omega_rad_s[ra.keep]
    z = ra.modes.zeta[ra.keep]
    b = ra.b_te
    q = np.zeros(len(w))
    qd = np.zeros(len(w))
    for hno, (a, ph) in enumerate(zip(amps, phases_rad), start=1):
        wh = hno * mesh_w_rad_s
        Q = b * a * np.exp(1j * ph) / (w ** 2 - wh ** 2 + 2j * z * w * wh)
        q += Q.real
        qd += (1j * wh * Q).real
    return q, qd


def locked_line_amplitude(ra: RotorAbsorber, mesh_w_rad_s: float, amps, phases_rad, harmonic: int = 1) -> float:
    """Peak housing acceleration [m/s^2] at harmonic ``harmonic`` of the mesh in the linear steady state
    with the absorber locked (a point mass): |sum_i phi_h,i (-(h w)^2) Q_i| over the kept modes, Q the
    modal solution of :func:`steady_initial_state` (the dropped modes' static part has no acceleration)."""
    w = ra.modes.omega_rad_s[ra.keep]
    z = ra.modes.zeta[ra.keep]
    a, ph = amps[harmonic - 1], phases_rad[harmonic - 1]
    wh = harmonic * mesh_w_rad_s
    Q = ra.b_te * a * np.exp(1j * ph) / (w ** 2 - wh ** 2 + 2j * z * w * wh)
    return float(abs(np.sum(ra.phi_h * (-(wh ** 2)) * Q)))


def simulate(ra: RotorAbsorber, duration_s: float, mesh_hz: float, gear_teeth: int, te_amps_m=(10e-6,),
             te_phases_rad=None, kind: str = "harmonic", locked: bool = False, h_s: float | None = None,
             output_fs_hz: float = 20e3, start: str = "steady", undamped: bool = False,
             spin: bool = True) -> RotorAbsorberRun:
    """Integrate rotor + absorber with RK4.

    * ``kind``: "harmonic" (TE at the mesh harmonics) or "step" (a TE step of te_amps_m[0] at t = 0).
    * ``start``: "steady" (linear steady state of the harmonic TE, absorber at its centrifugal offset)
      or "rest" (zero vibration, absorber at its centrifugal offset).
    * ``h_s``: default 0.25 / w_max of the kept modes, also <= 1/(40 f_m H).
    * ``undamped``: zero the modal and absorber damping (for the energy invariant).
    """
    if kind not in ("harmonic", "step"):
        raise PlantInputError(f"kind must be 'harmonic' or 'step', got {kind!r}", parameter="kind")
    if start not in ("steady", "rest"):
        raise PlantInputError(f"start must be 'steady' or 'rest', got {start!r}", parameter="start")
    if not (duration_s > 0 and mesh_hz > 0 and gear_teeth >= 1):
        raise PlantInputError("duration_s > 0, mesh_hz > 0 and gear_teeth >= 1 are required")
    amps = np.asarray(te_amps_m, dtype=float)
    phases = np.zeros_like(amps) if te_phases_rad is None else np.asarray(te_phases_rad, dtype=float)
    w = ra.modes.omega_rad_s[ra.keep]
    z = np.zeros_like(w) if undamped else ra.modes.zeta[ra.keep]
    c_a = 0.0 if undamped else ra.c_n_s_per_m
    wm = 2 * np.pi * mesh_hz
    h_max = min(0.25 / w.max(), 1.0 / (40 * mesh_hz * len(amps)))
    h = h_max if h_s is None else float(h_s)
    save_every = max(1, int(round(1.0 / (output_fs_hz * h))))
    h = 1.0 / (output_fs_hz * save_every) if h_s is None else h
    n_steps = int(np.ceil(duration_s / h / save_every)) * save_every
    omega_g = 2 * np.pi * mesh_hz / gear_teeth if spin else 0.0
    if kind == "harmonic" and start == "steady":
        q0, qd0 = steady_initial_state(ra, wm, amps, phases)
    else:
        q0, qd0 = np.zeros(len(w)), np.zeros(len(w))
    rigid = np.flatnonzero(w == 0.0)
    phi_g = ra.phi_g
    for i in rigid:
        qd0[i] += omega_g / phi_g[i] / len(rigid)
    m, r, k = ra.mass_kg, ra.radius_m, ra.k_n_per_m
    x0 = 0.0 if locked or k <= m * omega_g ** 2 else m * r * omega_g ** 2 / (k - m * omega_g ** 2)
    out = kern.rk4_rotor_absorber(
        np.ascontiguousarray(q0), np.ascontiguousarray(qd0), x0, 0.0, np.ascontiguousarray(w ** 2),
        np.ascontiguousarray(2 * z * w), np.ascontiguousarray(ra.b_te), np.ascontiguousarray(phi_g),
        np.ascontiguousarray(ra.phi_h), amps, phases, wm, 0 if kind == "harmonic" else 1,
        m, r, k, c_a, bool(locked) or m == 0.0, h, n_steps, save_every)
    ts = out.t_s
    # static correction of the dropped modes on the housing displacement
    if kind == "harmonic":
        e = sum(a * np.cos((j + 1) * wm * ts + p) for j, (a, p) in enumerate(zip(amps, phases)))
    else:
        e = np.full_like(ts, amps[0])
    return RotorAbsorberRun(t_s=ts, housing_m=out.housing_m + ra.static_housing_per_te * e,
                            housing_accel_m_s2=out.housing_accel_m_s2, x_m=out.x_m, gear_rate_rad_s=out.gear_rate_rad_s,
                            torque_nm=out.torque_nm, h_s=h, locked=bool(locked),
                            final_state=RotorAbsorberState(q=out.q, qd=out.qd, x=out.x, xd=out.xd))


def energy(ra: RotorAbsorber, q, qd, x, xd) -> float:
    """Total mechanical energy of rotor + absorber (J), exact Lagrangian form (see module doc)."""
    w = ra.modes.omega_rad_s[ra.keep]
    thd = float(ra.phi_g @ qd)
    m, r = ra.mass_kg, ra.radius_m
    return float(0.5 * qd @ qd + 0.5 * np.sum(w ** 2 * q ** 2) + 0.5 * m * xd ** 2
                 + 0.5 * m * (2 * r * x + x * x) * thd ** 2 + 0.5 * ra.k_n_per_m * x ** 2)
