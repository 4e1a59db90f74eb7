"""Control goals on the rotor and their frequency-domain optimum (docs/housing.rst, "Control goals").

A goal is a weighted error vector e (K entries) whose sum of squares the controller minimises:

* ``point``: the acceleration of one sensor (the first of ``sensors``; today's goal);
* ``points``: the accelerations of several sensors, each times its weight (default 1: one unit, m/s^2);
* ``mesh_force``: the dynamic mesh force K_m (c.x - e) [N], cancelled at its source;
* ``kinetic_energy``: sqrt(m/2) u_z', sqrt(I_x/2) phi_x', sqrt(I_y/2) phi_y' of the housing (u_z at its
  centre of mass, x and y principal axes; the point housing has the first only), so that sum e^2 is its
  kinetic energy [J].

At one line the optimum forces are u = -G^+ d (G the K x J goal receptance per unit actuation, d the
goal error per the TE): least squares for K > J, exact cancellation for J = K, and the minimum-norm
cancelling forces for J > K (what FxLMS reaches from zero weights). :func:`goal_optimum` gives them and
what every goal gets meanwhile; :func:`goal_plant` is the goal as a loop plant for :func:`avc.fxlms`.
SI units; Hz at the edge; torques reported as T/R_g.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avc import checks
from avc.engine.rotor import check_scenario, parse_concepts
from avc.errors import InputError

GOALS = ("point", "points", "mesh_force", "kinetic_energy")
KINDS = ("disp", "vel", "acc")


@dataclass(frozen=True)
class GoalErrors:
    """The error vector of a goal on a built rotor: ``names`` (K), ``rows`` (K, N) displacement rows,
    weights included, ``kind`` (the derivative each row is read in: "acc", "vel" or "disp"), and
    ``te_direct`` (K,): the part of the error per metre of TE not through the structure (mesh force:
    -K_m)."""

    goal: str
    names: tuple
    rows: np.ndarray
    kind: str
    te_direct: np.ndarray


def goal_errors(model, goal: str, sensors=("housing",), weights=None, kind: str = "acc") -> GoalErrors:
    """The error rows of ``goal`` on ``model`` (a plant.rotor.RotorModel). ``sensors``: for "point" (the
    first) and "points": rotor DOF names or housing points, "housing" being the centre of mass, read as
    ``kind`` ("acc" m/s^2, "vel" m/s or "disp" m); ``weights``: one per sensor for "points" (default 1)."""
    from plant.rotor import output_row

    goal = checks.choice(goal, "goal", GOALS)
    kind = checks.choice(kind, "kind", KINDS)
    n = model.n_dof
    if goal in ("point", "points"):
        sensors = checks.names(sensors, "sensors", "rotor DOF names or housing points")
        if goal == "point":
            sensors = sensors[:1]
        w = np.ones(len(sensors)) if weights is None or goal == "point" else np.asarray(weights, dtype=float)
        if w.shape != (len(sensors),) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise InputError(f"weights: one positive finite weight per sensor ({len(sensors)}), got {weights!r}",
                             parameter="weights")
        rows = []
        for s in sensors:
            try:
                rows.append(output_row(model, "housing.centre" if s == "housing" else s))
            except ValueError as exc:
                raise InputError(str(exc).replace("extra_outputs", "sensors"), parameter="sensors") from None
        return GoalErrors(goal, tuple(sensors), np.array(rows) * w[:, None], kind, np.zeros(len(sensors)))
    if goal == "mesh_force":
        km = model.params.mesh_k_n_per_m
        return GoalErrors(goal, ("mesh_force",), km * model.mesh_c[None, :], "disp", np.array([-km]))
    hd = list(model.housing_dofs)
    mass = np.diag(model.M)[hd]         # diag(m, I_x, I_y): principal axes at the centre of mass
    rows = np.zeros((len(hd), n))
    rows[np.arange(len(hd)), hd] = np.sqrt(mass / 2)
    names = ("housing.ke_uz", "housing.ke_rx", "housing.ke_ry")[:len(hd)]
    return GoalErrors(goal, names, rows, "vel", np.zeros(len(hd)))


@dataclass(frozen=True)
class GoalOptimum:
    """The frequency-domain optimum of one goal at one line.

    ``method``: "least squares" (K > J), "exact" (J = K) or "minimum norm" (J > K). ``command``: (J,)
    complex actuator amplitudes [N or N m]; ``force_n``: their magnitudes, torques as T/R_g.
    ``uncontrolled`` and ``residual``: (K,) complex goal errors (amplitudes); ``cost_uncontrolled``,
    ``cost_residual``: the time mean of sum e_k(t)^2, sum |e_k|^2 / 2 (for kinetic_energy the mean
    kinetic energy [J]);
    ``others``: every goal -> (uncontrolled cost, cost under this goal's forces), what the other goals got
    meanwhile (for "point"/"points" with the same sensors)."""

    goal: str
    concepts: tuple
    mesh_hz: float
    method: str
    names: tuple
    command: np.ndarray
    force_n: np.ndarray
    uncontrolled: np.ndarray
    residual: np.ndarray
    cost_uncontrolled: float
    cost_residual: float
    others: dict

    @property
    def reduction_db(self) -> float:
        """10 log10 of the cost ratio, uncontrolled over controlled (positive: quieter)."""
        return float(10 * np.log10(self.cost_uncontrolled / max(self.cost_residual, 1e-300)))

    def to_dict(self) -> dict:
        return {"goal": self.goal, "concepts": list(self.concepts), "mesh_hz": self.mesh_hz, "method": self.method,
                "errors": list(self.names), "force_n": self.force_n.tolist(),
                "cost_uncontrolled": self.cost_uncontrolled, "cost_residual": self.cost_residual,
                "reduction_db": self.reduction_db,
                "others": {g: {"uncontrolled": a, "controlled": b} for g, (a, b) in self.others.items()}}

    def __repr__(self):
        return (f"GoalOptimum(goal={self.goal!r}, concepts={'+'.join(self.concepts)}, mesh_hz={self.mesh_hz:g}, "
                f"method={self.method!r}, force_n={np.round(self.force_n, 6).tolist()}, "
                f"reduction_db={self.reduction_db:.2f})")


def _responses(model, ms, ge: GoalErrors, inputs, omega: float) -> np.ndarray:
    """(K, n_in) complex goal errors per unit of each input (columns of generalised force), at omega."""
    g = 1.0 / (ms.omega_rad_s ** 2 - omega ** 2 + 2j * ms.zeta * ms.omega_rad_s * omega)
    H = (ge.rows @ ms.phi) @ (g[:, None] * (ms.phi.T @ inputs))
    return H * {"disp": 1.0, "vel": 1j * omega, "acc": -omega ** 2}[ge.kind]


def _build(scn, concept, variant):
    from plant.rotor import build_rotor, concept_vector, rotor_modes

    check_scenario(scn)
    concepts = parse_concepts(concept)
    variant = checks.choice(variant or scn.study.variant, "variant", ("single", "reaction"))
    model = build_rotor(scn.rotor, concept2=concepts[0] == "c2")
    F = np.column_stack([concept_vector(model, c, variant) for c in concepts])
    return concepts, model, rotor_modes(model), F


def goal_optimum(scn, concept, mesh_hz: float, goal: str = "points", sensors=("housing",), weights=None,
                 variant=None, kind: str = "acc") -> GoalOptimum:
    """The optimum forces of ``goal`` for ``concept`` (or a combination "c3+c4") at ``mesh_hz`` [Hz]
    against the scenario's first TE harmonic (``time.te_harmonics_m[0]`` at ``time.te_phases_deg[0]``).

    Parameters
    ----------
    scn : avc.scenario.Scenario
    concept : str or sequence of str
    mesh_hz : float
        The line [Hz].
    goal : {"point", "points", "mesh_force", "kinetic_energy"}
    sensors, weights
        The sensors of "point" (the first) and "points", with one weight each for "points".
    kind : {"acc", "vel", "disp"}
        What the sensors of "point" and "points" read.
    variant : {"single", "reaction"}, optional
        Default ``study.variant``.

    Returns
    -------
    GoalOptimum

    Examples
    --------
    >>> import avc
    >>> from avc.studies.goals import goal_optimum
    >>> scn = avc.load_scenario(overrides=["housing.model=rigid"])
    >>> opt = goal_optimum(scn, "c3", 300.0, "points", sensors=("housing", "housing.dvn_out"))
    >>> opt.method, bool(opt.cost_residual < opt.cost_uncontrolled)
    ('least squares', True)
    """
    from plant.rotor import TORQUE_CONCEPTS

    mesh_hz = checks.number(mesh_hz, "mesh_hz", 0.0, lo_open=True, unit="Hz")
    goal = checks.choice(goal, "goal", GOALS)
    concepts, model, ms, F = _build(scn, concept, variant)
    w = 2 * np.pi * mesh_hz
    te = scn.time.te_harmonics_m[0] * np.exp(1j * np.deg2rad(scn.time.te_phases_deg[0]))
    ges = {g: goal_errors(model, g, sensors, weights if g == "points" else None, kind) for g in GOALS}
    ge = ges[goal]
    d = (_responses(model, ms, ge, model.te_force[:, None], w)[:, 0] + ge.te_direct) * te
    G = _responses(model, ms, ge, F, w)
    K, J = G.shape
    u = -np.linalg.pinv(G) @ d          # least squares, exact or minimum norm: the Moore-Penrose solution
    method = "least squares" if K > J else "exact" if K == J else "minimum norm"
    others = {}
    for g, e in ges.items():
        dg = (_responses(model, ms, e, model.te_force[:, None], w)[:, 0] + e.te_direct) * te
        rg = dg + _responses(model, ms, e, F, w) @ u
        others[g] = (float(np.sum(np.abs(dg) ** 2) / 2), float(np.sum(np.abs(rg) ** 2) / 2))
    r = d + G @ u
    scale = np.array([1.0 / scn.rotor.gear_base_radius_m if c in TORQUE_CONCEPTS else 1.0 for c in concepts])
    return GoalOptimum(goal=ge.goal, concepts=concepts, mesh_hz=float(mesh_hz), method=method, names=ge.names,
                       command=u, force_n=np.abs(u) * scale, uncontrolled=d, residual=r,
                       cost_uncontrolled=float(np.sum(np.abs(d) ** 2) / 2),
                       cost_residual=float(np.sum(np.abs(r) ** 2) / 2), others=others)


def goal_plant(scn, concept, goal: str = "points", sensors=("housing",), weights=None, variant=None,
               kind: str = "acc"):
    """The goal as a :class:`plant.loop.Plant` for :func:`avc.fxlms`: inputs ``("te", *concepts)``, the TE the
    disturbance [m]; outputs the goal's errors (all of them error outputs), sampled at ``time.fs_hz``
    with the exact ZOH modal discretisation (``kind``: what the sensors of "point" and "points" read,
    "acc", "vel" or "disp"; the outputs are named ``<sensor>_<kind>``). Not for "mesh_force": its error
    K_m (c.x - e) takes the TE directly, and a TE held over each sample (the loop plant's input) would
    put the hold's step into it: at 300 Hz the sampled c.x lags e by half a sample, ~K_m e w T/2 = 70 N
    for 10 um, against a dynamic mesh force of 7.9 N (use :func:`goal_optimum`)."""
    from plant.discrete import discretize
    from plant.loop import Plant
    from plant.modal import ModalPlant

    goal = checks.choice(goal, "goal", GOALS)
    if goal == "mesh_force":
        raise InputError("goal: mesh_force has a direct TE term (-K_m e) the modal loop plant does not carry; "
                         "its optimum is in goal_optimum", parameter="goal")
    concepts, model, ms, F = _build(scn, concept, variant)
    ge = goal_errors(model, goal, sensors, weights, kind)
    b = np.column_stack([ms.phi.T @ model.te_force, ms.phi.T @ F])
    c = ge.rows @ ms.phi
    # the drive line's rigid roll moves no housing point and no mesh force (and the TE does not force it)
    # but to round-off; read in displacement or velocity its double integrator at z = 1 would then be a
    # marginal loop pole, so a rigid-body mode unseen by the errors or unforced is left out
    unseen = np.all(np.abs(c) <= 1e-9 * np.abs(c).max(), axis=0)
    unforced = np.all(np.abs(b) <= 1e-9 * np.abs(b).max(), axis=1)
    keep = ~((ms.omega_rad_s == 0) & (unseen | unforced))
    mp = ModalPlant(omega_rad_s=ms.omega_rad_s[keep], zeta=ms.zeta[keep], b_modal=b[keep], c_disp=c[:, keep],
                    input_names=("te",) + concepts, output_names=ge.names)
    dp = discretize(mp, scn.time.fs_hz)
    return Plant.from_discrete_modal(dp, outputs=[(nm, ge.kind) for nm in ge.names], disturbance_inputs=("te",),
                                     actuator_inputs=concepts, error_outputs=[f"{nm}_{ge.kind}" for nm in ge.names])


# ------------------------------------------------------------------------------------------------
# the goals side by side: every concept, both housing models (avc compare --goal)
# ------------------------------------------------------------------------------------------------
COMPARE_CONCEPTS = ("c1_torque", "c1_force", "c2", "c3", "c4")
COMPARE_SENSORS = ("housing", "housing.dvn_out", "housing.foot1")
HOUSINGS = ("point", "rigid")


@dataclass(frozen=True)
class GoalComparison:
    """``rows``: one dict per housing model, goal, concept and mesh frequency (housing, goal, concept,
    mesh_hz, method, force_n, power_va (stack concepts; else None), reduction_db, others_db: every goal ->
    its reduction in dB under this goal's forces, negative = louder); ``rankings``: housing -> goal -> the
    concepts, best first: the largest mean reduction of the goal over the mesh frequencies (each capped at
    CANCELLED_DB, exact cancellation, and rounded to 0.1 dB), then the smallest force (geometric mean);
    ``verdicts``: one line per goal, whether the rigid housing changes that ranking; ``settings``."""

    rows: list
    rankings: dict
    verdicts: list
    settings: dict

    def to_dict(self) -> dict:
        return {"settings": self.settings, "rows": self.rows, "rankings": self.rankings, "verdicts": self.verdicts}

    def __repr__(self):
        return f"GoalComparison(rows={len(self.rows)}, goals={self.settings['goals']}, verdicts={len(self.verdicts)})"


CANCELLED_DB = 200.0     # a reduction beyond this is exact cancellation to round-off


def _fxlms_beside(plant, scn, mesh_hz: float, duration_s, scale: float) -> dict:
    """The narrowband FxLMS run on a goal's loop plant (None: not run) at ``mesh_hz``: its tail force
    (times ``scale``: 1/R_g for a torque) and the goal's reduction, the sum of the errors' squared line
    amplitudes before over after [dB]."""
    if plant is None:
        return {"fxlms_force_n": None, "fxlms_reduction_db": None, "fxlms_converged": None}
    from avc.api import fxlms

    fs = scn.time.fs_hz
    n = np.arange(int(round(duration_s * fs)))
    d = scn.time.te_harmonics_m[0] * np.cos(2 * np.pi * mesh_hz * n / fs)
    r = fxlms(plant, disturbance=d, form="narrowband", frequencies_hz=[mesh_hz]).result
    if r.diverged:
        return {"fxlms_force_n": None, "fxlms_reduction_db": None, "fxlms_converged": False}
    levels = r.sensors if r.sensors else [{"uncontrolled_db": r.uncontrolled_db, "residual_db": r.residual_db}]
    before = sum(10 ** (lv["uncontrolled_db"][0] / 10) for lv in levels)
    after = sum(10 ** (lv["residual_db"][0] / 10) for lv in levels)
    return {"fxlms_force_n": float(r.force_amp_n[0] * scale), "fxlms_reduction_db": _db(before, after),
            "fxlms_converged": r.converged_s is not None}


def _db(before: float, after: float) -> float:
    return float(10 * np.log10(before / max(after, 1e-300))) if before > 0 else 0.0


def goal_compare(scn, goals=GOALS, mesh_hz=(150.0, 300.0, 500.0, 800.0), sensors=COMPARE_SENSORS,
                 concepts=COMPARE_CONCEPTS, fxlms_duration_s: float | None = 2.0) -> GoalComparison:
    """Each goal's frequency-domain optimum for each concept at each mesh frequency, on the scenario's
    housing geometry with ``housing.model`` "point" and "rigid" (the rest of the scenario as given), and
    beside it the narrowband FxLMS run on the goal's loop plant (:func:`goal_plant`, the TE's first
    harmonic, exact model, the default step) over ``fxlms_duration_s`` [s]: its force and goal
    reduction over the last 20 % of the run (``fxlms_force_n``, ``fxlms_reduction_db``; None for
    "mesh_force", whose error the sampled loop plant cannot carry, and with ``fxlms_duration_s=None``).
    ``sensors``: the sensors of "point" (the first) and "points". Returns a :class:`GoalComparison`."""
    from dataclasses import replace

    from plant.piezo import piezo_drive
    from plant.rotor import build_rotor, concept_vector, rotor_modes

    check_scenario(scn)
    goals = tuple(checks.choice(g, "goal", GOALS) for g in checks.names(goals, "goals", "goal names"))
    concepts = tuple(parse_concepts(c)[0] for c in concepts)
    freqs = [checks.number(f, "mesh_hz", 0.0, lo_open=True, unit="Hz") for f in mesh_hz]
    fxlms_duration_s = checks.optional(checks.number, fxlms_duration_s, "fxlms_duration_s", 0.0, 60.0,
                                       lo_open=True, unit="s")
    rows, rankings = [], {}
    for hm in HOUSINGS:
        s = replace(scn, rotor=replace(scn.rotor, housing=replace(scn.housing, model=hm)))
        rankings[hm] = {}
        for goal in goals:
            key = {}
            for c in concepts:
                model = build_rotor(s.rotor, concept2=c == "c2")
                ms, fv = rotor_modes(model), concept_vector(model, c, s.study.variant)
                logs, red = [], []
                plant = (goal_plant(s, c, goal, sensors=sensors)
                         if fxlms_duration_s is not None and goal != "mesh_force" else None)
                for f in freqs:
                    opt = goal_optimum(s, c, f, goal, sensors=sensors)
                    power = None
                    if c in ("c3", "c4"):
                        w = 2 * np.pi * f
                        h_rr = np.sum((fv @ ms.phi) ** 2 / (ms.omega_rad_s ** 2 - w ** 2
                                                            + 2j * ms.zeta * ms.omega_rad_s * w))
                        power = float(piezo_drive(w, opt.command[0], h_rr, s.piezo).power_va)
                    rows.append({"housing": hm, "goal": goal, "concept": c, "mesh_hz": f, "method": opt.method,
                                 "force_n": float(opt.force_n[0]), "power_va": power,
                                 "reduction_db": opt.reduction_db,
                                 "others_db": {g: _db(*opt.others[g]) for g in GOALS},
                                 **_fxlms_beside(plant, s, f, fxlms_duration_s, opt.force_n[0] / abs(opt.command[0])
                                                 if abs(opt.command[0]) > 0 else 1.0)})
                    logs.append(np.log(max(opt.force_n[0], 1e-300)))
                    red.append(min(opt.reduction_db, CANCELLED_DB))
                key[c] = (-round(float(np.mean(red)), 1), float(np.mean(logs)))
            rankings[hm][goal] = sorted(concepts, key=key.get)
    verdicts = []
    for goal in goals:
        a, b = rankings["point"][goal], rankings["rigid"][goal]
        verdicts.append(f"{goal}: the rigid housing {'leaves the ranking as it is' if a == b else 'changes the ranking'}"
                        f" (best first; point housing: {', '.join(a)}; rigid: {', '.join(b)})")
    settings = {"goals": list(goals), "mesh_hz": freqs, "sensors": list(sensors), "concepts": list(concepts),
                "variant": scn.study.variant, "te_m": scn.time.te_harmonics_m[0],
                "force": "frequency-domain optimum u = -pinv(G) d at the mesh line (torque as T/R_g)",
                "fxlms": None if fxlms_duration_s is None else
                f"narrowband FxLMS on the goal's loop plant, exact model, default step, {fxlms_duration_s:g} s; "
                "force and reduction over the last 20 % of the run"}
    return GoalComparison(rows=rows, rankings=rankings, verdicts=verdicts, settings=settings)
