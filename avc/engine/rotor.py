"""The geared rotor as a loop plant: concepts as actuators, the housing (and further DOFs) as sensors,
the gear mesh TE as the drive.

:func:`rotor_loop` builds everything one run on the rotor needs (the modal plant, its exact ZOH
discretisation, the :class:`plant.loop.Plant` with its roles, the mesh excitation and the drive);
:func:`rotor_plant` returns only the Plant (the library's entry point for the rotor).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from avc import checks
from avc.engine.drive import Drive, mesh_drive
from avc.errors import InputError, ScenarioError
from plant.rotor import CONCEPTS, VARIANTS

STACK = ("c3", "c4")
TORQUE = ("c1_torque", "c2")


@dataclass(frozen=True, eq=False)
class RotorLoop:
    """One rotor set-up: ``concepts`` (the actuators, in order), ``modal`` (plant.modal.ModalPlant),
    ``discrete`` (its ZOH discretisation), ``plant`` (plant.loop.Plant: errors = the accelerations of
    ``sensors``), ``displacement_outputs`` (one per actuator), ``exc`` (the mesh excitation) and
    ``drive`` (the TE as exact tones at the tachometer phase)."""

    concepts: tuple
    sensors: tuple
    variant: str
    modal: object
    discrete: object
    plant: object
    displacement_outputs: tuple
    exc: object
    drive: Drive

    def self_receptance(self, f_hz) -> np.ndarray:
        """(n_f, J): each actuator's receptance at its own coordinate [m/N or rad/(N m)]."""
        J = len(self.concepts)
        H = self.modal.receptance(np.atleast_1d(f_hz))
        return np.stack([H[:, 1 + j, 1 + j] for j in range(J)], axis=1)

    def receptance_matrix(self, f_hz) -> np.ndarray:
        """(n_f, J, J): actuator-coordinate displacement j per actuator force k (cross receptances)."""
        J = len(self.concepts)
        return self.modal.receptance(np.atleast_1d(f_hz))[:, 1:1 + J, 1:1 + J]


def parse_concepts(concept) -> tuple:
    """'c3' -> ('c3',); 'c3+c4' or ('c3', 'c4') -> ('c3', 'c4'); validated (names, distinct, c2 alone)."""
    cs = tuple(c.strip() for c in concept.split("+")) if isinstance(concept, str) else checks.names(
        concept, "concept", "concept names")
    for c in cs:
        if c not in CONCEPTS:
            raise InputError(f"concept must be one of {', '.join(CONCEPTS)} or a combination like c3+c4, "
                             f"got {c!r}", parameter="concept")
    if len(set(cs)) != len(cs):
        raise InputError(f"concept: a combination needs distinct concepts, got {'+'.join(cs)}", parameter="concept")
    if "c2" in cs and len(cs) > 1:
        raise InputError("concept: c2 has its own 76-DOF plant and cannot be combined; combine c1_force, "
                         "c1_torque, c3 and c4", parameter="concept")
    return cs


# Peak memory per simulated sample of one run (excitation, noise, records): the measured peak with
# room for more harmonics and sensors (benchmarks/NOTES.md).
BYTES_PER_SAMPLE = 256
MIN_SAMPLES = 16


def check_duration(duration_s: float, fs_hz: float, mesh_hz: float) -> None:
    """``duration_s`` [s] at ``fs_hz`` must hold one period of ``mesh_hz`` (the slowest) and
    MIN_SAMPLES samples, and its samples must fit the memory budget (avc.memory)."""
    from avc.memory import check_memory

    t_min = max(1.0 / mesh_hz, MIN_SAMPLES / fs_hz)
    if duration_s < t_min * (1 - 1e-9):
        raise InputError(f"duration_s must be at least one mesh period and {MIN_SAMPLES} samples, "
                         f"{t_min:.4g} s here (mesh {mesh_hz:g} Hz, fs {fs_hz:g} Hz), got {duration_s:g}",
                         parameter="duration_s")
    n = duration_s * fs_hz
    check_memory(n * BYTES_PER_SAMPLE, f"duration_s {duration_s:g} at time.fs_hz {fs_hz:g} ({n:.3g} samples)",
                 parameter="duration_s")


def check_truncation(scn, top_line_hz: float, what: str) -> None:
    """``time.truncate_above_hz`` (when on) must lie above ``top_line_hz`` [Hz], the highest line the
    run controls (``what`` says which): a cut below it would drop the very modes that respond there and
    leave only their static correction, a model of another plant."""
    cut = scn.time.truncate_above_hz
    if cut > 0 and cut <= top_line_hz:
        raise InputError(f"time.truncate_above_hz: {cut:g} Hz is not above {what}, {top_line_hz:g} Hz: the modes "
                         f"that respond there would be cut out of the model; give a cut above {top_line_hz:g} Hz "
                         "(a few times above keeps the model close) or 0 to keep every mode",
                         parameter="time.truncate_above_hz")


PARTS_KEPT = 16


def _actuator_outputs(concepts) -> tuple:
    return ("actuator",) if len(concepts) == 1 else tuple(f"actuator:{c}" for c in concepts)


@functools.lru_cache(maxsize=PARTS_KEPT)
def _rotor_parts(rotor, concepts, variant, sensors, fs_hz, cutoff_hz):
    """(modal plant, its ZOH discretisation, the loop Plant) of one rotor set-up, made once per process
    for the last PARTS_KEPT set-ups (a study runs the same concept at many mesh frequencies and seeds).
    Their arrays are made read-only, so a kept set-up cannot be changed behind a later run's back; the
    Plant's own memo (paths, bounds) is then kept with it."""
    from avc.loop_plant import Plant
    from plant.discrete import discretize
    from plant.errors import PlantInputError
    from plant.rotor import modal_plant

    try:
        modal = modal_plant(rotor, concepts, variant, extra_outputs=sensors[1:])
        dp = discretize(modal, fs_hz, cutoff_hz=cutoff_hz)
    except PlantInputError as exc_:
        if exc_.parameter == "extra_outputs":       # the sensors after the housing
            raise InputError(str(exc_).replace("extra_outputs", "sensors"), parameter="sensors") from exc_
        if exc_.parameter != "cutoff_hz":
            raise
        key = "time.truncate_above_hz"          # the scenario key the cutoff comes from
        raise ScenarioError(str(exc_).replace("cutoff_hz", key), parameter=key) from exc_
    outs = [("housing", "acc")] + [(s, "acc") for s in sensors[1:]] + [(a, "disp") for a in _actuator_outputs(concepts)]
    plant = Plant.from_discrete_modal(dp, outputs=outs, disturbance_inputs=("te",), actuator_inputs=concepts,
                                      error_outputs=[f"{s}_acc" for s in sensors])
    for obj in (modal, dp):
        for v in vars(obj).values():
            if isinstance(v, np.ndarray):
                v.flags.writeable = False
    return modal, dp, plant


def rotor_loop(scn, concept, mesh_hz: float, duration_s: float, variant=None, mesh_hz_end=None,
               sensors=("housing",), mesh_step=None) -> RotorLoop:
    """Validate a rotor case and build its loop plant and drive (see :class:`RotorLoop`).

    ``concept``: a concept or a combination ("c3+c4"); ``sensors``: "housing" and further rotor DOF
    names (e.g. "dvn4.uz") or housing points (e.g. "housing.dvn_out", docs/housing.rst), their
    accelerations being the error signals; ``mesh_hz`` [Hz] (and
    ``mesh_hz_end`` for a linear run-up), ``duration_s`` [s]; ``mesh_step`` (t_step_s, mesh_hz_after): the
    mesh frequency steps from ``mesh_hz`` to ``mesh_hz_after`` at t_step_s, the phase continuous (the
    tones exact on both sides; :func:`plant.excitation.stepped_excitation`)."""
    from plant.errors import PlantInputError
    from plant.excitation import mesh_excitation, stepped_excitation

    check_scenario(scn)
    concepts = parse_concepts(concept)
    fs = scn.time.fs_hz
    mesh_hz = checks.number(mesh_hz, "mesh_hz", 0.0, fs / 2, lo_open=True, hi_open=True, unit="Hz (below fs/2)")
    if mesh_hz_end is not None:
        mesh_hz_end = checks.number(mesh_hz_end, "mesh_hz_end", 0.0, fs / 2, lo_open=True, hi_open=True,
                                    unit="Hz (below fs/2)")
    duration_s = checks.number(duration_s, "duration_s", 0.0, lo_open=True, unit="s")
    check_duration(duration_s, fs, min(mesh_hz, mesh_hz if mesh_hz_end is None else mesh_hz_end))
    if mesh_step is not None:
        if mesh_hz_end is not None:
            raise InputError("mesh_step: a step starts from a constant speed; give mesh_hz_end or mesh_step",
                             parameter="mesh_step")
        if not (isinstance(mesh_step, (tuple, list)) and len(mesh_step) == 2):
            raise InputError(f"mesh_step: expected (t_step_s, mesh_hz_after), got {mesh_step!r}", parameter="mesh_step")
        t_step = checks.number(mesh_step[0], "mesh_step", 0.0, duration_s, lo_open=True, hi_open=True, unit="s")
        f_after = checks.number(mesh_step[1], "mesh_step", 0.0, fs / 2, lo_open=True, hi_open=True,
                                unit="Hz (below fs/2)")
        mesh_step = (t_step, f_after)
    sensors = checks.names(sensors, "sensors", "rotor DOF names or housing points")
    if sensors[0] != "housing" or len(set(sensors)) != len(sensors):
        raise InputError(f"sensors: the housing first, then distinct rotor DOF names or housing points (e.g. "
                         f"housing.dvn_out), got {','.join(sensors)}",
                         parameter="sensors")
    variant = variant or getattr(scn.study, "variant", "single")
    checks.choice(variant, "variant", VARIANTS)
    top = max(mesh_hz, mesh_hz if mesh_hz_end is None else mesh_hz_end, 0.0 if mesh_step is None else mesh_step[1])
    check_truncation(scn, top, "the mesh frequency" if mesh_hz_end is None else "the run-up's highest mesh frequency")
    cut = scn.time.truncate_above_hz
    modal, dp, plant = _rotor_parts(scn.rotor, concepts, variant, sensors, float(fs), cut if cut > 0 else None)
    try:
        te = tuple(scn.time.te_harmonics_m)
        ph = tuple(np.deg2rad(scn.time.te_phases_deg)) if len(scn.time.te_phases_deg) == len(te) else None
        speed = mesh_hz if mesh_hz_end is None or mesh_hz_end == mesh_hz else (mesh_hz, mesh_hz_end)
        exc = mesh_excitation(fs, duration_s, mesh_hz=speed, teeth=scn.time.gear_teeth, te_amp_m=te,
                              te_phase_rad=ph)
        if mesh_step is not None:
            exc = stepped_excitation(exc, *mesh_step)
    except PlantInputError as exc_:           # the scenario's TE harmonics and teeth
        raise ScenarioError(str(exc_), parameter="time") from exc_
    act_out = _actuator_outputs(concepts)
    return RotorLoop(concepts=concepts, sensors=sensors, variant=variant, modal=modal, discrete=dp, plant=plant,
                     displacement_outputs=tuple(f"{a}_disp" for a in act_out), exc=exc, drive=mesh_drive(exc))


def rotor_plant(scn, concept, variant=None, sensors=("housing",)):
    """The rotor as a :class:`plant.loop.Plant` for ``concept`` (or a combination "c3+c4"): inputs
    ``("te", *concepts)`` with "te" the disturbance, outputs the accelerations of ``sensors`` (errors) and
    each actuator's displacement ("actuator_disp", or "actuator:<c>_disp"), sampled at time.fs_hz.

    Examples
    --------
    >>> import avc
    >>> p = avc.rotor_plant(avc.load_scenario(), "c4")
    >>> p.input_names, p.output_names, p.n_blocks
    (('te', 'c4'), ('housing_acc', 'actuator_disp'), 75)
    """
    check_scenario(scn)
    mesh_hz = min(300.0, 0.25 * scn.time.fs_hz)      # any line below fs/2: the plant does not depend on it
    return rotor_loop(scn, concept, mesh_hz, max(0.01, 1.0 / mesh_hz, MIN_SAMPLES / scn.time.fs_hz), variant,
                      sensors=sensors).plant


def check_scenario(scn, param: str = "scn"):
    """``scn`` must be a rotor Scenario (avc.load_scenario)."""
    from avc.scenario import Scenario

    return checks.instance(scn, param, Scenario, "a rotor Scenario (avc.load_scenario())")
