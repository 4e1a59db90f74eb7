"""Several actuators at once: the least-effort forces that cancel the housing response to the TE.

For one housing sensor and n actuators with housing receptances H_j (row H, 1 x n) the cancelling
forces with the least weighted effort sum_j w_j |F_j|^2 are

    F = -W^-1 H^H (H W^-1 H^H)^-1 y_TE,     i.e.  F_j = -(conj(H_j)/w_j) y_TE / sum_k |H_k|^2/w_k,

with y_TE = te_amplitude_m * H_hTE (docs/rotor.rst). W = I gives the minimum-norm forces. All
actuation is in N: a torque concept (c1_torque) acts through the unit vector scaled by R_g, so its
force is the equivalent force T/R_g as in every other table.

Efforts (``effort=``):
* "force": w_j = 1 for every actuator (minimum 2-norm of the forces).
* "power": w_j = the stack's apparent power per N^2 at that frequency, Eq. 19 with its own self
  receptance (docs/piezo.rst): w_j = |1 + K_p H_rr,j|^2 |Y_j| / (2 (K_p d33)^2) [VA/N^2], so the
  effort is the total paper-style stack power sum_j W_A,j. A non-stack actuator (c1_force, c1_torque)
  has no modelled electrical power; it counts by force, priced at the mean of the stack weights of the
  combination at that frequency (a newton from it costs what an average stack newton costs). A
  combination without a stack cannot take the power effort (InputError).
* custom: ``weights=(w_1, ..., w_n)`` (> 0, one per actuator, constant over the band, or an
  (n_f, n) array).

Stack drive with every force acting (not only its own): the stack j sits at coordinate r_j, whose
displacement is x_r,j = sum_k H_{r_j,k} F_k (cross receptances f_j^T H f_k). From the stack law
F_j = K_p (d33 V_j - x_r,j) and the charge law that reproduces Eq. 18's admittance for any load,
Q_j = C0 (1 - k^2) V_j + (C0 k^2 / d33) x_r,j:

    V_j = (F_j + K_p x_r,j) / (K_p d33),   I_j = s [C0 (1 - k^2) V_j + (C0 k^2/d33) x_r,j],
    W_j = |V_j| |I_j| / 2.

As in docs/piezo.rst (Eq. 16), x_r holds the motion the actuator forces cause, not the TE-induced
motion of the actuator coordinate, which is reported beside (``te_stroke_m``) and is larger. With the other forces zero these are docs/piezo.rst's V = F_r(1 + K_p H_rr)/(K_p d33), I = Y V and
W_A = |V|^2 |Y|/2. The paper-style single-actuator figure (its own displacement only) is kept beside.

One sensor facts (what the summary shows): the minimum-norm |F|_2 = |y|/sqrt(sum |H_k|^2) never
exceeds the best single force |y|/max|H_k|, and the largest actuator force shrinks too, but the sum
sum_j |F_j| can never beat the best single concept (|y| <= sum |H_j||F_j| <= max|H| sum |F_j|).
Likewise the weighted optimum never exceeds the best single paper-style power; the power with the
full x_r, which couples the stacks, can.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from avc import checks
from avc.errors import InputError
from avc.studies.frequency import PIEZO_CONCEPTS, RotorFRF, study_on_grid, validate_band
from avc.scenario import Scenario
from plant.piezo import piezo_drive
from plant.rotor import TORQUE_CONCEPTS, VARIANTS, concept_vector

COMBINABLE = ("c1_torque", "c1_force", "c3", "c4")
EFFORTS = ("force", "power")
BEAT_TOL = 1e-9        # a ratio counts as "beats" when below 1 - BEAT_TOL (ties are not wins)


def parse_combine(spec) -> tuple:
    """``"c3+c4"`` -> ("c3", "c4"); two or three distinct concepts of COMBINABLE."""
    allowed = f"two or three distinct of {', '.join(COMBINABLE)} joined by '+', e.g. c3+c4"
    names = tuple(s.strip() for s in str(spec).split("+"))
    for c in names:
        if c == "c2":
            raise InputError(f"concepts: c2 has its own 76-DOF plant and cannot be combined with the "
                             f"baseline-plant concepts; allowed: {allowed}", parameter="concepts")
        if c not in COMBINABLE:
            raise InputError(f"concepts: unknown concept {c!r}; allowed: {allowed}", parameter="concepts")
    if len(set(names)) != len(names):
        raise InputError(f"concepts: duplicate concept in {spec!r}; allowed: {allowed}", parameter="concepts")
    if not 2 <= len(names) <= 3:
        raise InputError(f"concepts: got {len(names)} concept(s) in {spec!r}; allowed: {allowed}", parameter="concepts")
    return names


def check_effort(effort) -> str:
    return checks.choice(effort, "effort", EFFORTS)


def min_effort_forces(h, y, weights) -> np.ndarray:
    """F = -W^-1 H^H (H W^-1 H^H)^-1 y per frequency; h (n_f, n_s, n), y (n_f, n_s), weights (n_f, n)."""
    winv_hh = np.conj(np.swapaxes(h, 1, 2)) / weights[:, :, None]          # (n_f, n, n_s)
    a = h @ winv_hh                                                         # (n_f, n_s, n_s)
    return -(winv_hh @ np.linalg.solve(a, y[:, :, None]))[:, :, 0]


def stack_power_weight(omega, h_rr, piezo) -> np.ndarray:
    """Eq. 19 apparent power per N^2 with the stack's own receptance: |1+K_p H|^2 |Y| / (2 (K_p d33)^2)."""
    kp, d = piezo.stiffness_n_per_m, piezo.d33_m_per_v
    g = 1.0 + kp * h_rr
    y = 1j * omega * piezo.capacitance_f * (1.0 - piezo.coupling_k2 / g)
    return np.abs(g) ** 2 * np.abs(y) / (2.0 * (kp * d) ** 2)


def stack_drive(omega, force_n, x_r_m, piezo) -> tuple:
    """(V, I, W) of a stack delivering ``force_n`` while its coordinate moves ``x_r_m`` (complex)."""
    kp, d, c0, k2 = piezo.stiffness_n_per_m, piezo.d33_m_per_v, piezo.capacitance_f, piezo.coupling_k2
    v = (force_n + kp * x_r_m) / (kp * d)
    i = 1j * omega * (c0 * (1.0 - k2) * v + (c0 * k2 / d) * x_r_m)
    return v, i, 0.5 * np.abs(v) * np.abs(i)


@dataclass(frozen=True)
class CombineResult:
    """Per-frequency arrays (axis 0 = f_hz; axis 1 = the concepts in order). Peak amplitudes, SI."""

    concepts: tuple
    effort: str
    weights_rule: str
    variant: str
    f_hz: np.ndarray
    te_m: float
    y_te_m: np.ndarray             # housing displacement from the TE (complex, m)
    h_m_per_n: np.ndarray          # (n_f, n) housing receptance per N (T/R_g for torques)
    h_rr_m_per_n: np.ndarray       # (n_f, n, n) receptances between the actuator coordinates
    weights: np.ndarray            # (n_f, n)
    force_n: np.ndarray            # (n_f, n) complex combined forces
    x_r_m: np.ndarray              # (n_f, n) complex actuator-coordinate displacement, all forces
    alone_force_n: np.ndarray      # (n_f, n) complex force of each concept acting alone (Eq. 13)
    stacks: dict = field(default_factory=dict)   # stack concept -> dict of arrays (see study)

    # ----- totals and comparisons -------------------------------------------------------------
    @property
    def sum_force_n(self):
        return np.sum(np.abs(self.force_n), axis=1)

    @property
    def norm2_force_n(self):
        return np.sqrt(np.sum(np.abs(self.force_n) ** 2, axis=1))

    @property
    def max_force_n(self):
        return np.max(np.abs(self.force_n), axis=1)

    @property
    def effort_value(self):
        """sum_j w_j |F_j|^2 (N^2 for the force effort, VA for the power effort)."""
        return np.sum(self.weights * np.abs(self.force_n) ** 2, axis=1)

    @property
    def stack_names(self):
        return tuple(c for c in self.concepts if c in self.stacks)

    @property
    def sum_power_va(self):
        return sum(self.stacks[c]["power_va"] for c in self.stack_names)

    @property
    def sum_power_own_va(self):
        return sum(self.stacks[c]["power_own_va"] for c in self.stack_names)

    @property
    def best_single_force_n(self):
        return np.min(np.abs(self.alone_force_n), axis=1)

    @property
    def best_single_force_concept(self):
        return np.array(self.concepts)[np.argmin(np.abs(self.alone_force_n), axis=1)]

    def _alone_power(self):
        return np.column_stack([self.stacks[c]["alone_power_va"] for c in self.stack_names])

    @property
    def best_single_power_va(self):
        """Least paper-style power among the stack concepts of the combination, each acting alone."""
        return np.min(self._alone_power(), axis=1)

    @property
    def best_single_power_concept(self):
        return np.array(self.stack_names)[np.argmin(self._alone_power(), axis=1)]

    def ratios_db(self) -> dict:
        """Combination / best single: 20 log10 for forces, 10 log10 for powers (< 0: combination wins)."""
        b = self.best_single_force_n
        out = {"sum_force_db": 20 * np.log10(self.sum_force_n / b),
               "norm2_force_db": 20 * np.log10(self.norm2_force_n / b),
               "max_force_db": 20 * np.log10(self.max_force_n / b)}
        if self.stacks:
            out["power_db"] = 10 * np.log10(self.sum_power_va / self.best_single_power_va)
            out["power_own_db"] = 10 * np.log10(self.sum_power_own_va / self.best_single_power_va)
        return out

    def summary(self) -> dict:
        """Where and by how much the combination beats the best single concept over the band."""
        out = {}
        for key, r in self.ratios_db().items():
            lin = 10 ** (r / (10 if key.startswith("power") else 20))
            win = lin < 1 - BEAT_TOL
            out[key] = {"frac_beats": float(np.mean(win)), "ranges_hz": ranges(self.f_hz, win),
                        "median_db": float(np.median(r)), "best_db": float(np.min(r)),
                        "worst_db": float(np.max(r))}
        tot = self.sum_force_n
        out["force_share_median"] = {c: float(np.median(np.abs(self.force_n[:, j]) / tot))
                                     for j, c in enumerate(self.concepts)}
        if self.stacks:
            out["power_share_median"] = {c: float(np.median(self.stacks[c]["power_va"] / self.sum_power_va))
                                         for c in self.stack_names}
        return out

    def at(self, f_hz) -> dict:
        """The numbers at the grid point nearest ``f_hz``."""
        i = int(np.argmin(np.abs(self.f_hz - f_hz)))
        r = self.ratios_db()
        d = {"f_hz": float(self.f_hz[i]),
             "force_n": {c: float(abs(self.force_n[i, j])) for j, c in enumerate(self.concepts)},
             "sum_force_n": float(self.sum_force_n[i]), "norm2_force_n": float(self.norm2_force_n[i]),
             "best_single_force_n": float(self.best_single_force_n[i]),
             "best_single_force_concept": str(self.best_single_force_concept[i]),
             "ratios_db": {k: float(v[i]) for k, v in r.items()}}
        if self.stacks:
            d.update(power_va={c: float(self.stacks[c]["power_va"][i]) for c in self.stack_names},
                     power_own_va={c: float(self.stacks[c]["power_own_va"][i]) for c in self.stack_names},
                     voltage_v={c: float(abs(self.stacks[c]["voltage_v"][i])) for c in self.stack_names},
                     sum_power_va=float(self.sum_power_va[i]),
                     best_single_power_va=float(self.best_single_power_va[i]),
                     best_single_power_concept=str(self.best_single_power_concept[i]))
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False)

    def to_dict(self) -> dict:
        """Plain-Python dict (magnitudes and phases of the complex quantities)."""
        from avc.io import to_jsonable

        js = {
            "concepts": list(self.concepts), "effort": self.effort, "weights_rule": self.weights_rule,
            "variant": self.variant, "te_amplitude_m": self.te_m, "f_hz": self.f_hz,
            "reported_as": {c: ("torque / R_g" if c in TORQUE_CONCEPTS else "force") for c in self.concepts},
            "forces": {c: {"force_n": np.abs(self.force_n[:, j]),
                           "phase_deg": np.degrees(np.angle(self.force_n[:, j])),
                           "alone_force_n": np.abs(self.alone_force_n[:, j]),
                           "weight": self.weights[:, j]}
                       for j, c in enumerate(self.concepts)},
            "stacks": {c: {"voltage_v": np.abs(s["voltage_v"]), "current_a": np.abs(s["current_a"]),
                           "power_va": s["power_va"], "stroke_m": np.abs(s["x_r_m"]),
                           "own_voltage_v": np.abs(s["voltage_own_v"]),
                           "own_current_a": np.abs(s["current_own_a"]), "power_own_va": s["power_own_va"],
                           "alone_power_va": s["alone_power_va"], "te_stroke_m": s["te_stroke_m"]}
                       for c, s in self.stacks.items()},
            "totals": {"sum_force_n": self.sum_force_n, "norm2_force_n": self.norm2_force_n,
                       "max_force_n": self.max_force_n, "effort": self.effort_value},
            "best_single": {"force_n": self.best_single_force_n,
                            "force_concept": self.best_single_force_concept.tolist()},
            "ratios_db": self.ratios_db(),
            "summary": self.summary(),
            "notes": {"power": "W = |V||I|/2 (Eq. 19, peak amplitudes) with the full actuator-coordinate "
                               "displacement of all forces; power_own_va: the paper-style figure with the "
                               "stack's own displacement only",
                      "ratios": "combination / best single concept of the combination at each point; "
                                "20 log10 for forces, 10 log10 for powers; negative = combination wins",
                      "best_single": "each concept alone with the other actuators absent (Eq. 13, Eq. 19); in "
                                     "the combination a stack with a small force still draws power to follow "
                                     "the motion the other forces cause at its coordinate",
                      "te_stroke_m": "the TE-induced motion at each stack coordinate (|H_r,TE| e); like "
                                     "docs/piezo.rst (Eq. 16), V, I and W leave it out"},
        }
        if self.stacks:
            js["totals"].update(sum_power_va=self.sum_power_va, sum_power_own_va=self.sum_power_own_va)
            js["best_single"].update(power_va=self.best_single_power_va,
                                     power_concept=self.best_single_power_concept.tolist())
        return to_jsonable(js)


def ranges(f_hz, mask) -> list:
    """[[f_first, f_last], ...] of the runs of grid points where ``mask`` holds."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if start is not None and (not m or i == len(mask) - 1):
            end = i if m else i - 1
            out.append([float(f_hz[start]), float(f_hz[end])])
            start = None
    return out


def _weights(effort, weights, concepts, w, h_self, piezo):
    n_f, n = len(w), len(concepts)
    if weights is not None:
        wt = np.asarray(weights, dtype=float)
        if wt.shape == (n,):
            wt = np.broadcast_to(wt, (n_f, n))
        if wt.shape != (n_f, n) or not np.all(np.isfinite(wt)) or np.any(wt <= 0):
            raise InputError(f"weights: give {n} finite weights > 0 (one per concept of "
                             f"{'+'.join(concepts)}), or an array of shape ({n_f}, {n}); got {weights!r}",
                             parameter="weights")
        return np.array(wt), "custom"
    check_effort(effort)
    if effort == "force":
        return np.ones((n_f, n)), "force: w_j = 1 (minimum-norm forces)"
    stacks = [j for j, c in enumerate(concepts) if c in PIEZO_CONCEPTS]
    if not stacks:
        raise InputError(f"effort: power: {'+'.join(concepts)} has no piezo stack (c3, c4) to price; "
                         f"allowed: force, or add c3 or c4", parameter="effort")
    wt = np.empty((n_f, n))
    for j in stacks:
        wt[:, j] = stack_power_weight(w, h_self[:, j], piezo)
    mean = wt[:, stacks].mean(axis=1)
    for j in set(range(n)) - set(stacks):
        wt[:, j] = mean
    rule = "power: w_j = stack apparent power per N^2 (Eq. 19, own receptance)"
    if len(stacks) < n:
        rule += "; non-stack actuators count by force at the mean stack weight"
    return wt, rule


def combine_study(scn: Scenario, concepts, effort="force", weights=None, f_hz=None, variant=None,
                  f_min_hz=None, f_max_hz=None, points=None) -> CombineResult:
    """The least-effort cancelling forces of ``concepts`` (tuple or "c3+c4") over the band."""
    checks.instance(scn, "scn", Scenario, "a rotor Scenario (avc.load_scenario())")
    concepts = parse_combine(concepts if isinstance(concepts, str) else
                             "+".join(checks.names(concepts, "concepts", "concept names")))
    check_effort(effort)
    if effort == "power" and weights is None and not any(c in PIEZO_CONCEPTS for c in concepts):
        raise InputError(f"effort: power: {'+'.join(concepts)} has no piezo stack (c3, c4) to price; "
                         f"allowed: force, or add c3 or c4", parameter="effort")
    if weights is not None:
        weights = checks.real_array(weights, "weights", (1, 2))
    st = scn.study
    variant = st.variant if variant is None else variant
    checks.choice(variant, "variant", VARIANTS)
    if f_hz is not None:
        f_hz = checks.real_array(f_hz, "f_hz", 1)
        if f_hz.size == 0 or np.any(f_hz <= 0):
            raise InputError(f"f_hz: give at least one frequency, each > 0 Hz, got {f_hz.tolist()[:5]}",
                             parameter="f_hz")
    else:
        f_min_hz = st.f_min_hz if f_min_hz is None else f_min_hz
        f_max_hz = st.f_max_hz if f_max_hz is None else f_max_hz
        points = st.points if points is None else points
        validate_band(f_min_hz, f_max_hz, points)
        f_hz = np.linspace(f_min_hz, f_max_hz, int(points))
    alone = study_on_grid(scn, f_hz, variant, concepts)
    f = alone.f_hz
    w = 2 * np.pi * f
    pl = RotorFRF.build(scn.rotor)
    r_g = scn.rotor.gear_base_radius_m
    vecs = [concept_vector(pl.model, c, variant) * (r_g if c in TORQUE_CONCEPTS else 1.0) for c in concepts]
    g = pl.modal_den(w)
    n = len(concepts)
    y = pl.frf(w, pl.unit("housing"), pl.model.te_force, g) * alone.te_m
    h = np.column_stack([pl.frf(w, pl.unit("housing"), v, g) for v in vecs])
    hrr = np.empty((len(f), n, n), dtype=complex)
    for j in range(n):
        for k in range(n):
            hrr[:, j, k] = pl.frf(w, vecs[j], vecs[k], g)
    h_self = np.stack([hrr[:, j, j] for j in range(n)], axis=1)
    wt, rule = _weights(effort, weights, concepts, w, h_self, scn.piezo)
    F = min_effort_forces(h[:, None, :], y[:, None], wt)
    x_r = np.einsum("fjk,fk->fj", hrr, F)
    alone_F = np.column_stack([alone.force[c] / (r_g if c in TORQUE_CONCEPTS else 1.0) for c in concepts])
    stacks = {}
    for j, c in enumerate(concepts):
        if c not in PIEZO_CONCEPTS:
            continue
        v, i, p = stack_drive(w, F[:, j], x_r[:, j], scn.piezo)
        own = piezo_drive(w, F[:, j], h_self[:, j], scn.piezo)
        stacks[c] = {"voltage_v": v, "current_a": i, "power_va": p, "x_r_m": x_r[:, j],
                     "voltage_own_v": own.voltage_v, "current_own_a": own.current_a,
                     "power_own_va": own.power_va, "alone_power_va": alone.piezo[c].power_va,
                     "te_stroke_m": np.abs(pl.frf(w, vecs[j], pl.model.te_force, g)) * alone.te_m}
    return CombineResult(concepts=concepts, effort="custom" if weights is not None else effort,
                         weights_rule=rule, variant=variant, f_hz=f, te_m=alone.te_m, y_te_m=y,
                         h_m_per_n=h, h_rr_m_per_n=hrr, weights=wt, force_n=F, x_r_m=x_r,
                         alone_force_n=alone_F, stacks=stacks)
