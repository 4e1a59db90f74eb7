"""The frequency-domain study of the four actuator concepts (Guan et al. 2004, §§4-7).

Everything is a vectorised modal sum (Eq. 8) over the band; SI inside, Hz at the edges.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace

import numpy as np

from avc import checks
from avc.errors import InputError
from avc.scenario import Scenario
from plant.modal import ModalSolution
from plant.piezo import piezo_drive
from plant.rotor import CONCEPTS, TORQUE_CONCEPTS, VARIANTS, RotorModel, build_rotor, concept_vector, rotor_modes

PIEZO_CONCEPTS = ("c3", "c4")


@dataclass(frozen=True)
class RotorFRF:
    """A built rotor with its modes, and helpers for modal-sum FRFs."""

    model: RotorModel
    modes: ModalSolution

    @classmethod
    def build(cls, scn_rotor, concept2=False) -> "RotorFRF":
        model = build_rotor(scn_rotor, concept2=concept2)
        return cls(model, rotor_modes(model))

    def modal_den(self, omega):
        """1/(s^2 + 2 zeta w s + w^2) on a grid, shape (n_f, n_modes)."""
        s = 1j * np.asarray(omega)[:, None]
        w = self.modes.omega_rad_s[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            return 1.0 / (s * s + 2.0 * self.modes.zeta[None, :] * w * s + w * w)

    def frf(self, omega, out_vec, in_vec, g=None):
        """Generalised receptance out_vec^T H(i omega) in_vec (Eq. 8), complex, shape (n_f,)."""
        g = self.modal_den(omega) if g is None else g
        phi = self.modes.phi
        return g @ ((out_vec @ phi) * (in_vec @ phi))

    def unit(self, name):
        v = np.zeros(self.model.n_dof)
        v[self.model.dof[name]] = 1.0
        return v


# The band's upper bound, as the scenario key study.f_max_hz allows (the FE rotor means nothing far above).
F_MAX_HZ = 5e4
# Peak memory per frequency point of `avc concepts` (75-DOF receptances of every concept), the
# measured peak with room (benchmarks/NOTES.md).
BYTES_PER_POINT = 6144


def validate_band(f_min_hz, f_max_hz, points):
    """The band [f_min_hz, f_max_hz] (finite, > 0, ordered, at most F_MAX_HZ) and its point count (>= 2)."""
    f_min_hz = checks.number(f_min_hz, "f_min_hz", 0.0, lo_open=True, unit="Hz")
    f_max_hz = checks.number(f_max_hz, "f_max_hz", 0.0, F_MAX_HZ, lo_open=True,
                             unit="Hz (the study.f_max_hz range)")
    if not f_max_hz > f_min_hz:
        raise InputError(f"f_max_hz: empty band: f_max_hz ({f_max_hz:g}) must exceed f_min_hz ({f_min_hz:g})",
                         parameter="f_max_hz")
    points = checks.count(points, "points", 2)
    from avc.memory import check_memory

    check_memory(float(points) * BYTES_PER_POINT, f"points {int(points)}", parameter="points")


@dataclass(frozen=True)
class ConceptStudy:
    """Results over the band. Forces are peak amplitudes in N (torques as |T|/R_g)."""

    variant: str
    f_hz: np.ndarray
    te_m: float
    h_hte: dict                # plant -> complex H_hTE (m/m): "baseline", "c2"
    housing_accel_te: dict     # plant -> complex housing acceleration for te_m of TE (m/s^2)
    mesh_force_n: np.ndarray   # complex dynamic mesh force (Eq. 10), baseline plant
    h_hr: dict                 # concept -> complex housing receptance per unit actuation (m/N or m/(N m))
    force: dict                # concept -> complex F_r (N or N m), Eq. 13
    h_rr: dict                 # concept -> complex receptance at the actuator coordinate
    piezo: dict                # c3, c4 -> PiezoDrive
    crosspoints_hz: list       # downward crossings of |F3| - |F4|
    gear_radius_m: float

    def force_n(self, concept) -> np.ndarray:
        """|F_r| in N; torques converted to the equivalent force |T|/R_g."""
        F = np.abs(self.force[concept])
        return F / self.gear_radius_m if concept in TORQUE_CONCEPTS else F

    def si_db(self, concept) -> np.ndarray:
        """Sensitivity index 20 log10 |H_hTE| (Eq. 22); concepts 1, 3, 4 share the baseline plant."""
        return 20 * np.log10(np.abs(self.h_hte["c2" if concept == "c2" else "baseline"]))

    @property
    def crosspoint_hz(self):
        return self.crosspoints_hz[0] if self.crosspoints_hz else None

    def to_dict(self) -> dict:
        """:func:`study_json` as plain Python (what ``avc concepts --json`` prints, less the scenario's
        name, the band summary and the housing-level note it adds)."""
        from avc.io import to_jsonable

        return to_jsonable(study_json(self))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False)


def crossings_down(f_hz, a, b) -> list:
    """Frequencies where |a| - |b| changes sign from + to -, by linear interpolation of log|a/b|."""
    r = np.log(np.abs(a) / np.abs(b))
    out = []
    for i in range(len(r) - 1):
        if r[i] > 0 and r[i + 1] <= 0:
            t = r[i] / (r[i] - r[i + 1])
            out.append(float(f_hz[i] + t * (f_hz[i + 1] - f_hz[i])))
    return out


def concept_study(scn: Scenario, f_min_hz=None, f_max_hz=None, points=None, variant=None,
                  concepts=CONCEPTS, allow_large: bool = False) -> ConceptStudy:
    """Required actuation of each concept to cancel the housing response to the TE (Eq. 13),
    piezo drive of concepts 3 and 4 (Eqs. 15-19), SI (Eq. 22) and the 3/4 cross-point.
    ``allow_large``: run even when the points are estimated above :mod:`avc.worklimits`' limits
    (refused otherwise, with the estimate, before the receptances are computed)."""
    checks.instance(scn, "scn", Scenario, "a rotor Scenario (avc.load_scenario())")
    st = scn.study
    f_min_hz = st.f_min_hz if f_min_hz is None else f_min_hz
    f_max_hz = st.f_max_hz if f_max_hz is None else f_max_hz
    points = st.points if points is None else points
    variant = st.variant if variant is None else variant
    validate_band(f_min_hz, f_max_hz, points)
    checks.choice(variant, "variant", VARIANTS)
    concepts = checks.names(concepts, "concepts", "concept names")
    for c in concepts:
        if c not in CONCEPTS:
            raise InputError(f"concepts: unknown concept {c!r}; allowed: {', '.join(CONCEPTS)}", parameter="concepts")
    if len(set(concepts)) != len(concepts):
        raise InputError(f"concepts: a concept is listed twice in {list(concepts)}", parameter="concepts")
    from avc import worklimits

    worklimits.check(worklimits.frequency_points(int(points), inputs=(("points", int(points)),)), allow_large)
    return study_on_grid(scn, np.linspace(f_min_hz, f_max_hz, int(points)), variant, concepts)


def study_on_grid(scn: Scenario, f_hz, variant: str = "single", concepts=CONCEPTS) -> ConceptStudy:
    """The concept study on any frequency grid ``f_hz`` (Hz, > 0); see :func:`concept_study`."""
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise InputError("frequencies must be finite and > 0 Hz", parameter="frequencies")
    if variant not in VARIANTS:
        raise InputError(f"variant: unknown variant {variant!r}; allowed: {', '.join(VARIANTS)}", parameter="variant")
    w = 2 * np.pi * f
    te = scn.excitation.te_amplitude_m
    plants = {"baseline": RotorFRF.build(scn.rotor)}
    if "c2" in concepts:
        plants["c2"] = RotorFRF.build(scn.rotor, concept2=True)
    h_hte, acc, h_hr, force, h_rr, piezo = {}, {}, {}, {}, {}, {}
    dens = {}
    for key, pl in plants.items():
        g = dens[key] = pl.modal_den(w)
        h_hte[key] = pl.frf(w, pl.unit("housing"), pl.model.te_force, g)
        acc[key] = -(w ** 2) * h_hte[key] * te
    base = plants["baseline"]
    mesh_x = base.frf(w, base.model.mesh_c, base.model.te_force, dens["baseline"])
    mesh_force = scn.rotor.mesh_k_n_per_m * (mesh_x - 1.0) * te
    for c in concepts:
        key = "c2" if c == "c2" else "baseline"
        pl = plants[key]
        fv = concept_vector(pl.model, c, variant)
        h_hr[c] = pl.frf(w, pl.unit("housing"), fv, dens[key])
        force[c] = -h_hte[key] * te / h_hr[c]
        h_rr[c] = pl.frf(w, fv, fv, dens[key])
        if c in PIEZO_CONCEPTS:
            piezo[c] = piezo_drive(w, force[c], h_rr[c], scn.piezo)
    cross = crossings_down(f, force["c3"], force["c4"]) if {"c3", "c4"} <= set(concepts) else []
    return ConceptStudy(variant=variant, f_hz=f, te_m=te, h_hte=h_hte, housing_accel_te=acc,
                        mesh_force_n=mesh_force, h_hr=h_hr, force=force, h_rr=h_rr, piezo=piezo,
                        crosspoints_hz=cross, gear_radius_m=scn.rotor.gear_base_radius_m)


def db(x, ref=1.0):
    return 20 * np.log10(np.abs(x) / ref)


def study_json(study: ConceptStudy) -> dict:
    """The JSON of ``avc concepts`` (dB re 1 m/s^2 for accelerations)."""
    w = 2 * np.pi * study.f_hz
    out = {
        "variant": study.variant,
        "te_amplitude_m": study.te_m,
        "f_hz": study.f_hz,
        "housing_accel_te_db": db(study.housing_accel_te["baseline"]),
        "mesh_force_n": np.abs(study.mesh_force_n),
        "si_db": {c: study.si_db(c) for c in study.force},
        "concepts": {},
        "crosspoint_hz": study.crosspoint_hz,
        "crosspoints_hz": study.crosspoints_hz,
    }
    if "c2" in study.housing_accel_te:
        out["housing_accel_te_c2_db"] = db(study.housing_accel_te["c2"])
    if study.crosspoint_hz is None:
        out["crosspoint_reason"] = ("|F3| never drops below |F4| inside the band"
                                    if "c3" in study.force else "concepts 3 and 4 not both computed")
    for c in study.force:
        d = {
            "force_n": study.force_n(c),
            "unit_accel_db": db(w ** 2 * study.h_hr[c]),
            "reported_as": "torque / R_g" if c in TORQUE_CONCEPTS else "force",
        }
        if c in study.piezo:
            p = study.piezo[c]
            d.update(voltage_v=np.abs(p.voltage_v), current_a=np.abs(p.current_a), power_va=p.power_va,
                     z_ext_over_z_p=p.z_ratio, stroke_m=p.stroke_m)
        out["concepts"][c] = d
    return out


def band_summary(study: ConceptStudy) -> dict:
    """Scalar comparisons the paper states in words (used by tests and the table)."""
    F = {c: study.force_n(c) for c in study.force}
    out = {}
    if {"c1_torque", "c2", "c3", "c4"} <= set(F):
        small = np.minimum(F["c3"], F["c4"])
        out["frac_c1_torque_above_c3_c4"] = float(np.mean(F["c1_torque"] > small))
        out["frac_c2_above_c3_c4"] = float(np.mean(F["c2"] > small))
    if {"c1_force", "c4"} <= set(F):
        out["median_db_c1_force_minus_c4"] = float(np.median(20 * np.log10(F["c1_force"] / F["c4"])))
    return out


def housing_level_origin(scn: Scenario, study: ConceptStudy) -> dict:
    """What sets the housing level: the counterfactual with equal shaft lengths (docs/rotor.rst).

    The mesh force pair is equal and opposite and the 1-DOF housing sees only the net bearing force,
    so with equal shaft lengths (the driving shaft given the driven shaft's length; the actuated driven
    shaft unchanged) the TE -> housing response falls to round-off. SI, every required force, voltage
    and power (and the absorber's mass effect) are then set by the length difference, while ratios of
    concepts (the 3/4 cross-point, F_c1_force/F_c4) are set by the actuated shaft and barely move.
    Returns a dict (dB, Hz, m) computed on the same band and variant as ``study``.
    """
    r = scn.rotor
    sym = with_rotor(scn, driving_shaft_length_m=r.driven_shaft_length_m)
    concepts = tuple(c for c in study.force if c != "c2")
    eq = study_on_grid(sym, study.f_hz, study.variant, concepts)
    drop = db(eq.housing_accel_te["baseline"]) - db(study.housing_accel_te["baseline"])
    out = {
        "set_by": "the shaft-length difference (the housing sees only the net bearing force of the "
                  "equal and opposite mesh force pair)" if not r.housing.rigid else
                  "the shaft-length difference (the rigid housing's centre moves with the net bearing force of the "
                  "equal and opposite mesh force pair; points off the centre also carry its couple, "
                  "docs/housing.rst)",
        "driving_shaft_length_m": r.driving_shaft_length_m,
        "driven_shaft_length_m": r.driven_shaft_length_m,
        "equal_lengths_m": r.driven_shaft_length_m,
        "equal_lengths_housing_drop_db_min": float(-np.max(drop)),
        "equal_lengths_housing_drop_db_median": float(-np.median(drop)),
        "crosspoint_hz": study.crosspoint_hz,
        "equal_lengths_crosspoint_hz": eq.crosspoint_hz,
    }
    s0, s1 = band_summary(study), band_summary(eq)
    if "median_db_c1_force_minus_c4" in s0:
        out["median_db_c1_force_minus_c4"] = s0["median_db_c1_force_minus_c4"]
        out["equal_lengths_median_db_c1_force_minus_c4"] = s1["median_db_c1_force_minus_c4"]
    return out


def with_rotor(scn: Scenario, **changes) -> Scenario:
    return replace(scn, rotor=replace(scn.rotor, **changes))


PARAMETRIC_CASES = (
    (9.52, 1.0), (6.35, 1.0), (12.7, 1.0), (9.52, 0.5), (9.52, 2.0),
)


def parametric_study(scn: Scenario, cases=PARAMETRIC_CASES, variant=None, f_min_hz=None, f_max_hz=None,
                     points=None, allow_large: bool = False) -> list:
    """§7: shaft diameter 6.35 / 9.52 / 12.7 mm and bearing stiffness x0.5 / x2 (K_btheta unchanged).
    ``allow_large``: as :func:`concept_study` (each case is one concept study)."""
    rows = []
    for d_mm, kscale in cases:
        s = with_rotor(scn, shaft_radius_m=d_mm * 1e-3 / 2,
                       bearing_k_n_per_m=scn.rotor.bearing_k_n_per_m * kscale)
        st = concept_study(s, f_min_hz, f_max_hz, points, variant, allow_large=allow_large)
        summ = band_summary(st)
        rows.append({
            "shaft_diameter_mm": d_mm,
            "bearing_stiffness_scale": kscale,
            "crosspoint_hz": st.crosspoint_hz,
            "crosspoints_hz": st.crosspoints_hz,
            "variant": st.variant,
            **summ,
            "_study": st,
        })
    return rows
