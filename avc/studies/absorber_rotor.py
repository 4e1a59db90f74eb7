"""Study: the passive internal-resonance absorber on the FE rotor, beside the active concepts.

Steady housing residual with and without the absorber at mesh frequencies, and its effect on a
transient (a TE step). A passive absorber needs no actuator: force and power are zero.
"""
from __future__ import annotations

import numpy as np

from avc.errors import InputError
from avc.scenario import Scenario
from avc.studies.result import StudyResult
from plant.absorber_rotor import TARGETS, build_rotor_absorber, locked_line_amplitude, simulate

DEFAULT_MESH_HZ = (150.0, 300.0, 500.0, 800.0)     # the fixed points; the tuning point joins them
# The steady runs' RK4 step: w_max h <= 0.8 on the stiffest kept mode (RK4 is stable to 2.8). Those
# modes answer the mesh harmonics quasi-statically, and the runs start from the linear steady state, so
# their free vibration is all the coarser step damps (0.2 % a step); simulate's own 0.25 / w_max is for
# transients. benchmarks/NOTES.md has the refinement behind it.
STEADY_OMEGA_H = 0.8
OUTPUT_FS_HZ = 20e3    # the saved samples (simulate's default)


def steady_step_s(w_max_rad_s: float, mesh_hz: float, n_harmonics: int) -> float:
    """RK4 step [s] of a steady run: w_max h <= STEADY_OMEGA_H, at most 1/40 of the top harmonic's
    period, and a whole fraction of the output sample interval."""
    h = min(STEADY_OMEGA_H / w_max_rad_s, 1.0 / (40.0 * mesh_hz * n_harmonics))
    return 1.0 / (OUTPUT_FS_HZ * int(np.ceil(1.0 / (OUTPUT_FS_HZ * h))))


def tone_amplitude(t_s, y, f_hz, periods=None) -> float:
    """Peak amplitude of the component of y at f_hz over the record (or its last ``periods`` periods):
    a least-squares fit of a cos + b sin + c (exact for a tone plus an offset whatever the record length;
    a single-bin DFT over a record that is not a whole number of periods leaks, 3e-4 at 300 Hz)."""
    t_s = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if periods is not None:
        keep = t_s >= t_s[-1] - periods / f_hz
        t_s, y = t_s[keep], y[keep]
    if len(t_s) < 3 or (t_s[-1] - t_s[0]) * f_hz < 1.0:
        raise ValueError("record shorter than one period")
    ph = 2 * np.pi * f_hz * (t_s - t_s[0])
    A = np.column_stack([np.cos(ph), np.sin(ph), np.ones_like(ph)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return float(np.hypot(coef[0], coef[1]))


def _db(a):
    return float(20 * np.log10(max(a, 1e-300)))


def _builder(scn: Scenario, target: str | None):
    ab = scn.absorber_on_rotor
    target = ab.target_mode if target is None else target
    if target not in TARGETS:
        raise InputError(f"target: unknown target {target!r}; allowed: {', '.join(TARGETS)}", parameter="target")
    return build_rotor_absorber(scn.rotor, ab.mass_kg, ab.radius_m, ab.damping_ratio, target)


class AbsorberRotorStudy(StudyResult):
    """What :func:`absorber_rotor_study` returns: the absorber's design on the rotor, one point per mesh
    frequency and the TE-step transient. Each point gives the housing line (dB re 1 m/s^2) against two
    baselines, named for what they are: ``housing_no_mass_db``, the rotor without the absorber (what a
    designer compares with before fitting it), and ``housing_locked_db``, the same mass locked to the
    gear (what the absorber's dynamics alone change); ``housing_with_db`` the absorber free. The changes
    ``attenuation_vs_no_mass_db`` and ``attenuation_vs_locked_db`` are > 0 where the housing got
    quieter."""


def tuning_point_hz(scn: Scenario, target: str | None = None) -> float:
    """The mesh frequency on the absorber's tuning: the target mode of the rotor that carries its mass."""
    return float(_builder(scn, target).target_f_hz)


def default_mesh_hz(scn: Scenario, target: str | None = None) -> list:
    """:data:`DEFAULT_MESH_HZ` and the tuning point (where the absorber can work), ascending."""
    f_t = tuning_point_hz(scn, target)
    return sorted(set(DEFAULT_MESH_HZ) | {round(f_t, 1)})


def absorber_rotor_study(scn: Scenario, target: str | None = None, mesh_hz=None,
                         transient_mesh_hz: float | None = None, progress=None,
                         transient: bool = True) -> "AbsorberRotorStudy":
    """The housing line (dB re 1 m/s^2) at each mesh frequency without the absorber, with its mass
    locked, and with it free, and a TE-step transient (locked and free, spinning at
    ``transient_mesh_hz``, default the tuning point); returns an :class:`AbsorberRotorStudy` (read like
    a dict). ``mesh_hz``: default :func:`default_mesh_hz` (the fixed points and the tuning point)."""
    mesh_hz = default_mesh_hz(scn, target) if mesh_hz is None else [float(f) for f in mesh_hz]
    for f in mesh_hz:
        if not np.isfinite(f) or f <= 0:
            raise InputError(f"mesh_hz: every mesh frequency must be a finite value > 0 Hz, got {f}",
                             parameter="mesh_hz")
    ra = _builder(scn, target)
    bare = build_rotor_absorber(scn.rotor, 0.0, ra.radius_m, ra.damping_ratio, target or scn.absorber_on_rotor.target_mode)
    z = scn.time.gear_teeth
    amps = scn.time.te_harmonics_m
    ph = np.deg2rad(scn.time.te_phases_deg)
    # settle time of the absorber itself (its own damping): the runs start from the linear steady state,
    # so only the absorber's own deviation decays; 4 time constants put the line within 0.002 dB of its end
    settle = 4.0 / max(ra.damping_ratio * 2 * np.pi * ra.target_f_hz, 1e-9)
    points = []
    for f in mesh_hz:
        dur = min(max(0.05, settle + 20.0 / f), 2.0)
        # the rotor without the absorber and with its mass locked are linear: their steady lines are closed
        # forms (a locked RK4 run from that steady state keeps it to 1e-6: tests/test_absorber_rotor.py)
        no_mass = locked_line_amplitude(bare, 2 * np.pi * f, amps, ph)
        locked = locked_line_amplitude(ra, 2 * np.pi * f, amps, ph)
        h = steady_step_s(float(ra.modes.omega_rad_s[ra.keep].max()), f, len(amps))
        run = simulate(ra, dur, f, z, amps, ph, kind="harmonic", locked=False, h_s=h, output_fs_hz=OUTPUT_FS_HZ)
        tail = run.t_s >= run.t_s[-1] - max(10.0 / f, 0.02)
        free = tone_amplitude(run.t_s[tail], run.housing_accel_m_s2[tail], f)
        if progress:
            progress()
            progress()
        points.append({
            "mesh_hz": f, "housing_no_mass_db": _db(no_mass), "housing_locked_db": _db(locked),
            "housing_with_db": _db(free),
            "attenuation_vs_no_mass_db": _db(no_mass) - _db(free),
            "attenuation_vs_locked_db": _db(locked) - _db(free),
            "absorber_stroke_max_m": float(np.max(np.abs(run.x_m - run.x_m[0]))),
            "absorber_offset_m": float(run.x_m[0]),
            "duration_s": dur, "step_s": run.h_s,
            "force_n": 0.0, "power_va": 0.0,
        })
    ft = ra.target_f_hz if transient_mesh_hz is None else float(transient_mesh_hz)
    tr = {}
    dur = 0.3
    for locked in ((True, False) if transient else ()):
        run = simulate(ra, dur, ft, z, (amps[0],), None, kind="step", start="rest", locked=locked)
        a = np.abs(run.housing_accel_m_s2)
        peak = float(a.max())
        above = np.flatnonzero(a > 0.01 * peak)
        tr[locked] = {"peak_m_s2": peak, "rms_m_s2": float(np.sqrt(np.mean(a ** 2))),
                      "ringdown_1pct_s": float(run.t_s[above[-1]]) if len(above) else 0.0,
                      "stroke_max_m": float(np.max(np.abs(run.x_m - run.x_m[0])))}
        if progress:
            progress()
    return AbsorberRotorStudy({
        "model": "FE rotor (modal, RK4) + radial absorber on the driven gear (Coriolis/centrifugal coupling)",
        "target_mode": target or scn.absorber_on_rotor.target_mode,
        "target_f_hz": ra.target_f_hz, "target_label": ra.target_label,
        "mass_kg": ra.mass_kg, "radius_m": ra.radius_m, "k_n_per_m": ra.k_n_per_m,
        "c_n_s_per_m": ra.c_n_s_per_m, "damping_ratio": ra.damping_ratio,
        "modes_kept": int(len(ra.keep)), "cutoff_hz": ra.cutoff_hz,
        "points": points,
        "transient": ({"kind": f"TE step of {amps[0] * 1e6:g} um at t = 0, spin at mesh {ft:.4g} Hz",
                       "locked": tr[True], "with": tr[False], "duration_s": dur} if transient else None),
        "baselines": {"no_mass": "the rotor without the absorber",
                      "locked": "the absorber's mass locked to the gear (a rigid point mass)"},
        "force_n": 0.0, "power_va": 0.0, "voltage_v": None, "current_a": None,
        "note": "passive absorber: no actuator force, voltage, current or power",
        "assumptions": [
            "absorber mass adds to the gear u_z mass and m r^2 to I_yg (locked = this rigid point mass)",
            "nonlinear coupling on theta_yg only (no coupling to gear translation)",
            f"modes above {ra.cutoff_hz:g} Hz dropped; their static part added to the housing displacement",
            "the rigid-body roll carries the spin; gear speed = 2 pi f_m / z_g",
            "harmonic runs start from the linear steady state, absorber at its centrifugal offset",
        ],
    })
