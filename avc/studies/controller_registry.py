"""What a controller-benchmark matrix is made of (:mod:`avc.studies.controllers`): the variants (how a
controller is configured) and the conditions (what a cell does to the loop), as named frozen records in
registries a user adds to, never a chain of ifs; and the checks of an entry. Units: SI, Hz, dB, s as named.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

from avc import checks
from avc.errors import InputError, InputTypeError
from avc.studies.controller_updates import UPDATES

INF = math.inf
MODEL_KINDS = ("exact", "identified", "online")


@dataclass(frozen=True)
class Variant:
    """How one controller is configured. ``form`` "narrowband" or "fir" (``taps``); ``normalized``;
    ``leak_db``: the leak beta chosen so that the closed form leaves this line attenuation with the
    exact model (None: no leak); ``harmonics`` controlled (1..); ``model``: the secondary-path model
    ("exact" from the plant, "identified" offline, "online" Eriksson-style); ``concept``: the
    actuator(s), a combination "c3+c4" for a multichannel loop (None: the benchmark's concept);
    ``mu_fraction``: the step size as this fraction of the exact model's bound (the update's own bound:
    :data:`UPDATES`); ``update``: the weight update, a key of :data:`UPDATES`."""

    name: str
    form: str = "narrowband"
    normalized: bool = False
    leak_db: float | None = None
    harmonics: int = 1
    model: str = "exact"
    concept: str | None = None
    taps: int | None = None
    mu_fraction: float = 0.1
    description: str = ""
    update: str = "fxlms"


@dataclass(frozen=True)
class Condition:
    """What a cell does to the loop. ``phase_error_deg``: the model's phase error phi (Shat = S e^{-j phi});
    ``gain_error``: its relative magnitude error (``|Shat| = (1 + g) |S|``); ``runup_ratio``: a linear
    run-up of the mesh frequency to this multiple of the start (exact TE at the instantaneous
    frequency); ``snr_ref_db`` / ``snr_err_db``: reference and error-sensor SNR (inf: none);
    ``mesh_step_ratio``: the mesh frequency steps to this multiple of the start at ``change_at`` (a fraction
    of the run), the phase continuous, the model scheduled on the tachometer; ``drift_parameter`` (a rotor
    stiffness, avc.engine.drift.DRIFT_PARAMETERS) times (1 + ``drift_fraction``) from ``change_at`` on (a
    step), or linearly over ``drift_span`` (a fraction of the run) in ``drift_segments`` steps: the physical
    plant changes, the controller's model does not."""

    name: str
    phase_error_deg: float = 0.0
    gain_error: float = 0.0
    runup_ratio: float | None = None
    snr_ref_db: float = INF
    snr_err_db: float = INF
    mesh_step_ratio: float | None = None
    drift_parameter: str | None = None
    drift_fraction: float = 0.0
    drift_span: float = 0.0
    drift_segments: int = 1
    change_at: float = 0.5
    description: str = ""

    @property
    def perturbs_model(self) -> bool:
        return self.phase_error_deg != 0.0 or self.gain_error != 0.0

    @property
    def changes_during_run(self) -> bool:
        """The speed steps or the plant drifts during the run (the cell measures the re-convergence)."""
        return self.mesh_step_ratio is not None or self.drift_parameter is not None

    def drift(self, duration_s: float):
        """The :class:`avc.engine.drift.StiffnessDrift` of a run of ``duration_s`` [s], or None."""
        if self.drift_parameter is None:
            return None
        from avc.engine.drift import StiffnessDrift

        t0 = self.change_at * duration_s
        return StiffnessDrift(self.drift_parameter, self.drift_fraction, t0,
                              None if self.drift_span == 0.0 else t0 + self.drift_span * duration_s,
                              self.drift_segments)


_VARIANTS = (
    Variant("fxlms-nb", description="narrowband FxLMS, two weights per line"),
    Variant("nfxlms-nb", normalized=True, description="normalised narrowband FxLMS"),
    Variant("leaky-nb", leak_db=20.0, description="leaky narrowband FxLMS (leak for 20 dB)"),
    Variant("fxlms-nb-2h", harmonics=2, description="narrowband FxLMS on the first two mesh harmonics"),
    Variant("fxlms-fir", form="fir", taps=32, description="FIR FxLMS, 32 taps"),
    Variant("nfxlms-fir", form="fir", taps=32, normalized=True, description="normalised FIR FxLMS, 32 taps"),
    Variant("fxlms-nb-id", model="identified", description="narrowband, model identified offline"),
    Variant("fxlms-nb-online", model="online", description="narrowband, model identified online"),
    Variant("fxlms-nb-mc", concept="c3+c4", description="multichannel narrowband, c3 and c4 together"),
    Variant("mfxlms-nb", update="modified", description="modified narrowband FxLMS: the error recomputed with the "
                                                        "current weights (at 0.1 of its own bound, 2/|Shat|^2)"),
)
_CONDITIONS = (
    Condition("nominal", description="exact model, constant speed, no noise"),
    *(Condition(f"phase-{p}", phase_error_deg=float(p), description=f"model phase error {p} deg")
      for p in (20, 40, 60, 80, 100)),
    Condition("gain-0.5", gain_error=-0.5, description="model magnitude half the true one"),
    Condition("gain-2", gain_error=1.0, description="model magnitude twice the true one"),
    Condition("runup", runup_ratio=1.5, description="run-up to 1.5 x the mesh frequency"),
    Condition("ref-snr-10", snr_ref_db=10.0, description="reference SNR 10 dB"),
    Condition("err-snr-20", snr_err_db=20.0, description="error-sensor SNR 20 dB"),
    Condition("mesh-step", mesh_step_ratio=1.1, description="mesh frequency steps to 1.1 x at half the run"),
    Condition("drift-bearing-x1.5", drift_parameter="bearing_k_n_per_m", drift_fraction=0.5,
              description="bearing stiffness steps to 1.5 x at half the run (the model stays nominal)"),
    Condition("drift-bearing-x0.5-ramp", drift_parameter="bearing_k_n_per_m", drift_fraction=-0.5, change_at=0.4,
              drift_span=0.2, drift_segments=8,
              description="bearing stiffness drifts linearly to 0.5 x from 40 to 60 % of the run (8 steps)"),
)
DEFAULT_VARIANTS = MappingProxyType({v.name: v for v in _VARIANTS})
DEFAULT_CONDITIONS = MappingProxyType({c.name: c for c in _CONDITIONS})
QUICK_VARIANTS = ("fxlms-nb", "nfxlms-nb", "leaky-nb", "fxlms-fir", "mfxlms-nb")
QUICK_CONDITIONS = ("nominal", "phase-60", "phase-100", "gain-2", "err-snr-20")
# what this benchmark leaves out: these need changes to the loop's kernel
NOT_COVERED = (
    "the modified FxLMS in the FIR form (on a broadband reference): the loop's kernel has it narrowband only",
    "the FIR form's per-eigenvector decay 1/(mu lambda_i) needs a white reference: checked on a small plant in the "
    "tests, not in this matrix (the rotor's reference is tonal)",
)


def variant_registry() -> dict:
    """A fresh dict of the built-in variants by name (add a :class:`Variant` and pass the dict)."""
    return dict(DEFAULT_VARIANTS)


def condition_registry() -> dict:
    """A fresh dict of the built-in conditions by name (add a :class:`Condition` and pass the dict)."""
    return dict(DEFAULT_CONDITIONS)


def _pick(items, registry, name, cls, quick_names):
    """Variants or conditions by name (from ``registry``), as records, or a mapping / sequence of records."""
    if items is None:
        items = quick_names
    if isinstance(items, dict) or isinstance(items, MappingProxyType):
        items = list(items.values())
    if isinstance(items, (str, bytes)) or not hasattr(items, "__iter__"):
        raise InputTypeError(f"{name}: expected names or {cls.__name__} records, got {items!r}", parameter=name)
    out = []
    for it in items:
        if isinstance(it, str):
            if it not in registry:
                raise InputError(f"{name}: unknown {it!r}; known: {', '.join(registry)}", parameter=name)
            it = registry[it]
        if not isinstance(it, cls):
            raise InputTypeError(f"{name}: expected names or {cls.__name__} records, got {type(it).__name__}",
                                 parameter=name)
        out.append(it)
    if not out:
        raise InputError(f"{name}: give at least one", parameter=name)
    names = [x.name for x in out]
    if len(set(names)) != len(names):
        raise InputError(f"{name}: names must be distinct, got {', '.join(names)}", parameter=name)
    return out


def _check_variant(v: Variant):
    checks.choice(v.form, "variants", ("narrowband", "fir"))
    checks.choice(v.update, "variants", tuple(UPDATES))
    if v.update == "modified" and (v.form != "narrowband" or v.model != "exact"):
        raise InputError(f"variants: {v.name}: the modified update runs narrowband with the model given (exact)",
                         parameter="variants")
    checks.choice(v.model, "variants", MODEL_KINDS)
    checks.count(v.harmonics, "variants", 1, 8)
    checks.number(v.mu_fraction, "variants", 0.0, 1.0, lo_open=True, hi_open=True)
    if v.leak_db is not None:
        checks.number(v.leak_db, "variants", 0.0, 300.0, lo_open=True, unit="dB")


def _check_condition(c: Condition):
    checks.number(c.phase_error_deg, "conditions", -180.0, 180.0, unit="deg")
    checks.number(c.gain_error, "conditions", -1.0, 100.0, lo_open=True)
    if c.runup_ratio is not None:
        checks.number(c.runup_ratio, "conditions", 0.0, 10.0, lo_open=True)
    if c.mesh_step_ratio is not None:
        checks.number(c.mesh_step_ratio, "conditions", 0.0, 10.0, lo_open=True)
        if c.runup_ratio is not None:
            raise InputError(f"conditions: {c.name} gives a run-up and a mesh step; give one", parameter="conditions")
    if c.drift_parameter is not None:
        from avc.engine.drift import DRIFT_PARAMETERS

        checks.choice(c.drift_parameter, "conditions", DRIFT_PARAMETERS)
        checks.number(c.drift_fraction, "conditions", -0.9, 10.0)
        checks.count(c.drift_segments, "conditions", 1, 10000)
        if c.runup_ratio is not None:
            raise InputError(f"conditions: {c.name} drifts during a run-up; a drift runs at a constant speed or "
                             "with a mesh step", parameter="conditions")
    checks.number(c.change_at, "conditions", 0.0, 1.0, lo_open=True, hi_open=True)
    checks.number(c.drift_span, "conditions", 0.0, 1.0 - c.change_at, hi_open=True)
    checks.snr_db(c.snr_ref_db, "conditions")
    checks.snr_db(c.snr_err_db, "conditions")
