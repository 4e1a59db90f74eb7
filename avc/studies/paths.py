"""Study: the primary and secondary paths of a concept, as a controls engineer inspects them.

The primary path runs from the transmission error (TE) to the error sensor, the secondary path from
each actuator to it. Each is given in the two forms that matter, labelled as what they are:

* the continuous receptance: the sensor's steady response to a continuous tone on the input (for
  the TE, which is a continuous excitation, this is also what the loop sees);
* the sampled path the loop's FxLMS adapts through: the actuator command held over each sample (ZOH),
  delayed by the computational delay, read at the sample instants, S(e^{jwT}) = e^{-jwT D} H_ZOH.

Units: the sensor's output kind (the rotor's error sensors read acceleration, m/s^2) per input unit
(m of TE; N of force, N m of torque for concepts 1 torque and 2). Impulse responses are the sampled
responses to a unit pulse held one sample (the secondary path's after its delay).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from avc.engine.paths import secondary_path
from avc.engine.rotor import parse_concepts, rotor_plant
from avc.io import to_jsonable
from avc.scenario import Scenario
from avc.studies.frequency import validate_band
from plant.rotor import TORQUE_CONCEPTS

DEFAULT_TAPS = 2048


@dataclass(frozen=True, eq=False)
class PathResponses:
    """What :func:`path_study` returns. Complex responses per frequency ``f_hz`` [Hz]; the secondary
    paths have one column per actuator (``actuators``), in ``output_unit`` per ``input_units``."""

    concept: str
    actuators: tuple
    sensor: str
    output_unit: str
    input_units: dict
    fs_hz: float
    delay_samples: int
    f_hz: np.ndarray = field(repr=False)
    primary_continuous: np.ndarray = field(repr=False)      # (n_f,): TE tone -> sensor
    secondary_continuous: np.ndarray = field(repr=False)    # (n_f, J): actuator tone -> sensor
    secondary_sampled: np.ndarray = field(repr=False)       # (n_f, J): held command, delayed -> sensor
    t_s: np.ndarray = field(repr=False)                     # (n_taps,)
    primary_impulse: np.ndarray = field(repr=False)         # (n_taps,): TE pulse held one sample
    secondary_impulse: np.ndarray = field(repr=False)       # (n_taps, J): command pulse, after the delay

    def to_dict(self) -> dict:
        """JSON-ready: magnitudes in dB re 1 (output unit per input unit) and phases in degrees."""
        def mag_phase(h):
            return {"magnitude_db": 20 * np.log10(np.maximum(np.abs(h), 1e-300)),
                    "phase_deg": np.degrees(np.angle(h))}
        out = {"concept": self.concept, "actuators": list(self.actuators), "sensor": self.sensor,
               "output_unit": self.output_unit, "input_units": self.input_units, "fs_hz": self.fs_hz,
               "delay_samples": self.delay_samples, "f_hz": self.f_hz,
               "primary": {"what": "TE -> sensor, continuous tone (what the loop sees of a continuous TE)",
                           **mag_phase(self.primary_continuous), "impulse": self.primary_impulse},
               "secondary": {}, "t_s": self.t_s}
        for j, a in enumerate(self.actuators):
            out["secondary"][a] = {
                "continuous": {"what": f"{a} -> sensor, continuous tone (receptance)",
                               **mag_phase(self.secondary_continuous[:, j])},
                "sampled": {"what": f"{a} command held over each sample (ZOH), {self.delay_samples} sample(s) "
                                    "of computational delay -> sensor at the sample instants (the loop's path)",
                            **mag_phase(self.secondary_sampled[:, j])},
                "impulse": self.secondary_impulse[:, j]}
        return to_jsonable(out)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False)


def path_study(scn: Scenario, concept: str, f_min_hz=None, f_max_hz=None, points=None,
               n_taps: int = DEFAULT_TAPS, variant=None) -> PathResponses:
    """The primary path (TE -> housing sensor) and the secondary path of each actuator of ``concept``
    (one concept or a combination "c3+c4") over ``f_min_hz``..``f_max_hz`` (default the scenario's
    study band, ``points`` frequencies), continuous and sampled, with ``n_taps`` samples of their
    impulse responses."""
    study = scn.study
    f_min_hz = study.f_min_hz if f_min_hz is None else float(f_min_hz)
    f_max_hz = study.f_max_hz if f_max_hz is None else float(f_max_hz)
    points = study.points if points is None else points
    validate_band(f_min_hz, f_max_hz, points)
    from avc.errors import InputError

    if isinstance(n_taps, bool) or int(n_taps) != n_taps or not 1 <= n_taps <= 1 << 20:
        raise InputError(f"n_taps: expected a whole number of samples in 1..{1 << 20}, got {n_taps!r}",
                         parameter="n_taps")
    concepts = parse_concepts(concept)
    plant = rotor_plant(scn, concept, variant)
    f = np.linspace(f_min_hz, f_max_hz, int(points))
    if f_max_hz >= plant.fs_hz / 2:
        raise InputError(f"f_max_hz: {f_max_hz:g} Hz lies at or above fs/2 = {plant.fs_hz / 2:g} Hz",
                         parameter="f_max_hz")
    delay = scn.time.delay_samples
    sensor = plant.output_names[plant.error_outputs[0]]
    te = plant.disturbance_inputs[0]
    acts = list(plant.actuator_inputs)
    tone = plant.tone_response(f, inputs=[te, *acts], outputs=[sensor])[:, 0, :]
    n = int(n_taps)
    return PathResponses(
        concept=concept, actuators=tuple(concepts), sensor=sensor, output_unit="m/s^2",
        input_units={"te": "m", **{c: "N m" if c in TORQUE_CONCEPTS else "N" for c in concepts}},
        fs_hz=float(plant.fs_hz), delay_samples=int(delay), f_hz=f,
        primary_continuous=tone[:, 0], secondary_continuous=tone[:, 1:],
        secondary_sampled=secondary_path(plant, f, delay)[:, 0, :],
        t_s=np.arange(n) / plant.fs_hz,
        primary_impulse=plant.impulse_response(n, te, sensor, 0),
        secondary_impulse=np.stack([plant.impulse_response(n, a, sensor, delay) for a in acts], axis=1))
