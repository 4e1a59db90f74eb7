"""The frozen result of one closed-loop run (:func:`avc.engine.loop.run_closed_loop`).

Levels are peak amplitudes in dB re 1 (error unit) from a single-bin DFT over an integer number of
base periods of the steady tail of the PHYSICAL error (``tail_e``; the measured error, with sensor
noise, is ``tail_e_measured``). Per-harmonic lists (``uncontrolled_db``, ``force_amp_n``, ...) are
those of error sensor 0 and actuator 0; ``sensors`` and ``actuators`` hold every channel when there
are several. Histories are 2-D: (samples, sensors) or (samples, actuators).
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class ClosedLoopResult:
    fs_hz: float
    delay_samples: int
    duration_s: float
    mesh_hz: float                      # base frequency at the end of the run [Hz] (the mesh frequency)
    harmonics: tuple
    form: str
    model: str
    mu: float
    mu_max: float | None
    diverged: bool
    diverged_at_s: float | None
    verdict: str
    uncontrolled_db: list
    residual_db: list
    attenuation_db: list
    rms_uncontrolled_m_s2: float
    rms_residual_m_s2: float
    converged_s: float | None           # max over the controlled lines of converged_s_per_harmonic (None if any is)
    force_amp_n: list
    force_phase_rad: list
    force_peak_n: float
    stroke_m: float
    stroke_amp_m: list
    xr_amp_m: list
    xr_phase_rad: list
    saturated: bool
    control_on_s: float
    n_actuators: int = 1
    n_sensors: int = 1
    sensors: list = field(default_factory=list)     # per error sensor: uncontrolled/residual/attenuation per harmonic
    actuators: list = field(default_factory=list)   # per actuator: force/xr amplitudes and phases, peak, stroke
    leaks: list = field(default_factory=list)       # beta_j per actuator
    force_clamped_samples: int = 0      # samples at which a force limit changed a command
    voltage_clamped_samples: int = 0    # samples at which a stack-voltage window changed one
    saturation: list = field(default_factory=list)   # which limits bit: "force", "voltage"
    model_tracking: str = "constant speed"            # run-up model: "instantaneous" or "final"
    mesh_hz_start: float | None = None                # first base frequency [Hz] (run-up: != mesh_hz)
    converged_s_per_harmonic: list = field(default_factory=list)   # [s] from control on, None = not converged
    convergence_rule: str = ""
    not_converged_why: list = field(default_factory=list)   # per harmonic: None or the reason
    saturated_at_end: list = field(default_factory=list)    # limits that still clamp in the final segment
    residual_before_stop_db: list | None = None       # diverged: line levels of the samples before the stop
    line_floor_db: list = field(default_factory=list)  # expected noise level of one envelope window per line
    residual_floor: str = ""                          # "sensor noise" or "numerical (no sensor noise)"
    residual_floor_db: list = field(default_factory=list)   # predicted noise floor of residual_db (same window)
    bound_rule: str = ""
    model_eigs: list = field(default_factory=list)    # multichannel: eigenvalues of Shat^H S per harmonic
    # histories
    t_dec_s: np.ndarray = field(repr=False, default=None)
    e_dec: np.ndarray = field(repr=False, default=None)          # (n, K) measured error
    f_dec: np.ndarray = field(repr=False, default=None)          # (n, J) actuator force (after the clamps)
    x_dec: np.ndarray = field(repr=False, default=None)          # (n, J) actuator-coordinate displacement
    lc_t_s: np.ndarray = field(repr=False, default=None)
    lc_db: np.ndarray = field(repr=False, default=None)
    tail_t_s: np.ndarray = field(repr=False, default=None)
    tail_e: np.ndarray = field(repr=False, default=None)         # (n, K) physical error
    tail_f: np.ndarray = field(repr=False, default=None)
    tail_x: np.ndarray = field(repr=False, default=None)
    tail_phase_rad: np.ndarray = field(repr=False, default=None)
    tail_e_uncontrolled: np.ndarray = field(repr=False, default=None)
    tail_e_measured: np.ndarray = field(repr=False, default=None)
    tail_e_uncontrolled_measured: np.ndarray = field(repr=False, default=None)
    lc_db_uncontrolled: np.ndarray = field(repr=False, default=None)
    line_t_s: np.ndarray = field(repr=False, default=None)       # envelope window centres [s]
    line_db: np.ndarray = field(repr=False, default=None)        # (H, windows) line level of sensor 0
    weights: np.ndarray = field(repr=False, default=None)        # (J, nw)
    weight_history: np.ndarray = field(repr=False, default=None)  # (n_w, J, nw) or (0, J, nw)
    shat: np.ndarray = field(repr=False, default=None)           # (K, J, M) FIR models

    def metrics(self) -> dict:
        """The scalar/list fields (JSON-friendly)."""
        return {k: v for k, v in asdict(self).items() if not isinstance(v, np.ndarray)}

    def histories(self) -> dict:
        """The array fields (for an npz file)."""
        return {k: v for k, v in asdict(self).items() if isinstance(v, np.ndarray)}

    def to_json(self) -> str:
        """The metrics as a JSON string (NaN-free)."""
        from avc.io import to_jsonable

        return json.dumps(to_jsonable(self.metrics()), allow_nan=False)
