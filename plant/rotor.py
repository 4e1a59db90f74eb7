"""The single-stage geared rotor FE model of docs/rotor.rst (Guan et al. 2004).

75 DOF (76 for concept 2): 24 three-DOF shaft nodes (u_z, theta_x, theta_y), motor theta_y,
load theta_y, housing u_z (and, for concept 2, the gear-body theta_y); the rigid housing
(docs/housing.rst) adds its rotations phi_x, phi_y as the last two DOFs. SI units throughout.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant import elements
from plant.modal import ModalPlant, ModalSolution, modal_solution
from plant.errors import PlantInputError
from plant.housing import BEARINGS, HousingParams, check_housing, housing_mass_matrix, layout, mount_stiffness, point_row

CONCEPTS = ("c1_torque", "c1_force", "c2", "c3", "c4")
VARIANTS = ("single", "reaction")
CONCEPT_TITLES = {
    "c1_torque": "concept 1, pure torque on the gear body (reported as T/R_g)",
    "c1_force": "concept 1, pure force on the gear body",
    "c2": "concept 2, gear-shaft torsional coupling (reported as T/R_g)",
    "c3": "concept 3, active bearing (driven-shaft outboard bearing)",
    "c4": "concept 4, active shaft transverse control (added bearing near the gear)",
}
TORQUE_CONCEPTS = ("c1_torque", "c2")


@dataclass(frozen=True)
class RotorParams:
    """Every parameter of the baseline of docs/rotor.rst, SI units. Defaults = the baseline."""

    driven_shaft_length_m: float = 0.216
    driving_shaft_length_m: float = 0.213
    shaft_radius_m: float = 4.76e-3
    stub_radius_m: float = 9.5e-3
    stub_length_m: float = 50.8e-3
    bearing_k_n_per_m: float = 2.0e7
    bearing_tilt_k_nm_per_rad: float = 1.0e3
    gear_mass_kg: float = 0.53
    pinion_mass_kg: float = 0.53
    gear_base_radius_m: float = 38.1e-3
    pinion_base_radius_m: float = 38.1e-3
    polar_inertia_factor: float = 0.42          # I_y = factor * m * R^2  [T]
    face_width_m: float = 9.53e-3               # only in I_x = I_y/2 + m W_f^2/12
    mesh_k_n_per_m: float = 1.48e8
    coupling_mass_kg: float = 0.313
    coupling_inertia_kg_m2: float = 5.05e-5
    torque_transducer_inertia_kg_m2: float = 5.05e-5
    motor_inertia_kg_m2: float = 3.45e-3
    load_inertia_kg_m2: float = 17.65e-3
    housing_mass_kg: float = 100.0
    youngs_modulus_pa: float = 207e9
    shear_modulus_pa: float = 79.3e9
    density_kg_m3: float = 7850.0
    modal_damping: float = 0.05
    outboard_bearing_offset_m: float = 0.065    # a_o  [T]
    gear_position_fraction: float = 0.5         # gear between Bout (0) and Bin (1)  [A]
    c4_side: str = "in"                         # added bearing on the inboard ("in") or outboard side [T]
    conn_lateral: str = "clamped"               # stub far end: "clamped" or "free" laterally  [A]
    concept2_isolator_hz: float = 50.0          # k_t = I_yg (2 pi f)^2  [A]
    element_refinement: int = 1                 # split every shaft element into this many
    housing: HousingParams = HousingParams()    # scenario section [housing]; default the paper's 1-DOF mass

    # derived quantities
    @property
    def gear_polar_inertia_kg_m2(self) -> float:
        return self.polar_inertia_factor * self.gear_mass_kg * self.gear_base_radius_m ** 2

    @property
    def pinion_polar_inertia_kg_m2(self) -> float:
        return self.polar_inertia_factor * self.pinion_mass_kg * self.pinion_base_radius_m ** 2

    @property
    def gear_diametral_inertia_kg_m2(self) -> float:
        return self.gear_polar_inertia_kg_m2 / 2 + self.gear_mass_kg * self.face_width_m ** 2 / 12

    @property
    def pinion_diametral_inertia_kg_m2(self) -> float:
        return self.pinion_polar_inertia_kg_m2 / 2 + self.pinion_mass_kg * self.face_width_m ** 2 / 12

    @property
    def concept2_kt_nm_per_rad(self) -> float:
        return self.gear_polar_inertia_kg_m2 * (2 * np.pi * self.concept2_isolator_hz) ** 2


@dataclass(frozen=True)
class RotorModel:
    """Assembled FE model. ``dof`` maps names to 0-based DOF indices."""

    params: RotorParams
    M: np.ndarray
    K: np.ndarray
    dof: dict
    dof_names: tuple
    mesh_c: np.ndarray          # (N,) global mesh vector: F_mesh = K_m (mesh_c . x - e)
    te_force: np.ndarray        # (N,) generalised force per metre of TE, K_m * mesh_c
    concept2: bool
    node_x_m: dict = field(default_factory=dict)   # per shaft, node positions
    housing_dofs: tuple = ()    # (u_z,) or, rigid, (u_z, phi_x, phi_y) of the centre of mass
    points: dict = field(default_factory=dict)     # housing point name -> (N,) row: its z displacement
    housing_layout: object = None                  # plant.housing.HousingLayout
    bearings: dict = field(default_factory=dict)   # bearing name -> (u_z DOF, theta_x DOF) of its node

    @property
    def n_dof(self) -> int:
        return int(self.M.shape[0])


def shaft_node_positions(length_m: float, a_o: float, gear_fraction: float, refinement: int) -> np.ndarray:
    """Node x positions on one shaft (from the coupling end): 3 elements to Bout, 4 to the gear, 4 to Bin."""
    x_gear = a_o + gear_fraction * (length_m - a_o)
    knots = [0.0, a_o, x_gear, length_m]
    counts = [3, 4, 4]
    xs = [0.0]
    for (x0, x1), n in zip(zip(knots[:-1], knots[1:]), counts):
        n_el = n * refinement
        xs.extend(list(x0 + (x1 - x0) * np.arange(1, n_el + 1) / n_el))
    return np.array(xs)


def _check(params: RotorParams) -> None:
    if params.c4_side not in ("in", "out"):
        raise PlantInputError(f"c4_side must be 'in' or 'out', got {params.c4_side!r}", parameter="c4_side")
    if params.conn_lateral not in ("clamped", "free"):
        raise PlantInputError(f"conn_lateral must be 'clamped' or 'free', got {params.conn_lateral!r}",
                              parameter="conn_lateral")
    if params.element_refinement < 1:
        raise PlantInputError("element_refinement must be >= 1", parameter="element_refinement")
    for L in (params.driven_shaft_length_m, params.driving_shaft_length_m):
        if not 0 < params.outboard_bearing_offset_m < L:
            raise PlantInputError("outboard_bearing_offset_m must lie inside the shaft length",
                                  parameter="outboard_bearing_offset_m")
    check_housing(params.housing)
    if not 0 < params.gear_position_fraction < 1:
        raise PlantInputError("gear_position_fraction must lie strictly between 0 and 1",
                              parameter="gear_position_fraction")


def build_rotor(params: RotorParams = RotorParams(), concept2: bool = False) -> RotorModel:
    """Assemble M and K of the geared rotor (docs/rotor.rst and docs/concepts.rst for ``concept2``)."""
    _check(params)
    p = params
    r = p.element_refinement
    x_drv = shaft_node_positions(p.driving_shaft_length_m, p.outboard_bearing_offset_m, p.gear_position_fraction, r)
    x_dvn = shaft_node_positions(p.driven_shaft_length_m, p.outboard_bearing_offset_m, p.gear_position_fraction, r)
    n_per = len(x_drv)
    n_nodes = 2 * n_per
    rigid = p.housing.rigid
    N = 3 * n_nodes + 3 + (1 if concept2 else 0) + (2 if rigid else 0)
    M = np.zeros((N, N))
    K = np.zeros((N, N))

    def node_dofs(n):  # 0-based node index -> (u_z, theta_x, theta_y)
        return 3 * n, 3 * n + 1, 3 * n + 2

    motor, load, housing = 3 * n_nodes, 3 * n_nodes + 1, 3 * n_nodes + 2
    gear_body = 3 * n_nodes + 3 if concept2 else None
    hdofs = (housing, N - 2, N - 1) if rigid else (housing,)

    def add(mat, idx, local):
        idx = np.asarray(idx)
        mat[np.ix_(idx, idx)] += local

    # shaft beam elements
    for offset, xs in ((0, x_drv), (n_per, x_dvn)):
        for e in range(n_per - 1):
            Ke, Me = elements.beam_matrices(xs[e + 1] - xs[e], p.shaft_radius_m, p.youngs_modulus_pa,
                                            p.shear_modulus_pa, p.density_kg_m3)
            idx = node_dofs(offset + e) + node_dofs(offset + e + 1)
            add(K, idx, Ke)
            add(M, idx, Me)

    # motor and load stubs (docs/rotor.rst): the stub lies outboard of its coupling, on
    # x in [-L_stub, 0]. With the element axis along +x, end 1 is the motor/load end (u_z, theta_x
    # clamped, theta_y = the motor/load DOF) and end 2 is the coupling node, so the coupling node
    # takes the end-2 block (K_{u_z theta_x} = -6EI/L^2, opposite in sign to the shaft element
    # that starts there). Local DOFs: (u1, tx1, ty1, u2, tx2, ty2).
    Ks, Ms = elements.beam_matrices(p.stub_length_m, p.stub_radius_m, p.youngs_modulus_pa,
                                    p.shear_modulus_pa, p.density_kg_m3)
    keep = [2, 3, 4, 5] if p.conn_lateral == "clamped" else [2, 5]
    for coupling_node, far in ((0, motor), (n_per, load)):
        u, tx, ty = node_dofs(coupling_node)
        idx = [far, u, tx, ty] if p.conn_lateral == "clamped" else [far, ty]
        add(K, idx, Ks[np.ix_(keep, keep)])
        add(M, idx, Ms[np.ix_(keep, keep)])

    # lumped masses: couplings C1, C2 at the shaft end nodes; C3 + transducer + load; motor; housing
    for coupling_node in (0, n_per):
        u, tx, ty = node_dofs(coupling_node)
        M[u, u] += p.coupling_mass_kg
        M[tx, tx] += p.coupling_inertia_kg_m2 / 2
        M[ty, ty] += p.coupling_inertia_kg_m2
    M[motor, motor] += p.motor_inertia_kg_m2
    M[load, load] += p.load_inertia_kg_m2 + p.coupling_inertia_kg_m2 + p.torque_transducer_inertia_kg_m2
    add(M, hdofs, housing_mass_matrix(p.housing, p.housing_mass_kg))

    # feature nodes
    bout, gear_local, bin_ = 3 * r, 7 * r, 11 * r
    pinion_node = gear_local
    gear_node = n_per + gear_local
    c3_node = n_per + bout
    c4_node = gear_node + r if p.c4_side == "in" else gear_node - r

    # gear and pinion bodies
    pu, ptx, pty = node_dofs(pinion_node)
    gu, gtx, gty = node_dofs(gear_node)
    M[pu, pu] += p.pinion_mass_kg
    M[ptx, ptx] += p.pinion_diametral_inertia_kg_m2
    M[pty, pty] += p.pinion_polar_inertia_kg_m2
    M[gu, gu] += p.gear_mass_kg
    M[gtx, gtx] += p.gear_diametral_inertia_kg_m2
    gear_theta = gear_body if concept2 else gty
    M[gear_theta, gear_theta] += p.gear_polar_inertia_kg_m2
    if concept2:
        add(K, [gear_body, gty], elements.spring2(p.concept2_kt_nm_per_rad))

    # bearings: K_b between node u_z and the housing under it; K_btheta on theta_x to ground (point
    # housing) or to the housing's phi_x (rigid: both are the slope dz/dy)
    bearing_nodes = dict(zip(BEARINGS, (bout, bin_, n_per + bout, n_per + bin_)))
    bearing_y = {b: (x_drv if b.startswith("drv") else x_dvn)[n % n_per] for b, n in bearing_nodes.items()}
    lay = layout(p.housing, bearing_y, p.gear_base_radius_m + p.pinion_base_radius_m)
    for b, node in bearing_nodes.items():
        u, tx, _ = node_dofs(node)
        if rigid:
            v = np.concatenate([[1.0], -point_row(*lay.bearing_xy_m[b])])
            add(K, [u, *hdofs], p.bearing_k_n_per_m * np.outer(v, v))
            add(K, [tx, hdofs[1]], elements.spring2(p.bearing_tilt_k_nm_per_rad))
        else:
            add(K, [u, housing], elements.spring2(p.bearing_k_n_per_m))
            K[tx, tx] += p.bearing_tilt_k_nm_per_rad
    if p.housing.has_mounts:
        add(K, hdofs, mount_stiffness(p.housing))

    # mesh: c on (u_zg, theta_xg, theta_yg, u_zp, theta_xp, theta_yp)
    mesh_idx = [gu, gtx, gear_theta, pu, ptx, pty]
    c_local = elements.mesh_vector(p.gear_base_radius_m, p.pinion_base_radius_m)
    mesh_c = np.zeros(N)
    mesh_c[mesh_idx] = c_local
    K += p.mesh_k_n_per_m * np.outer(mesh_c, mesh_c)
    te_force = p.mesh_k_n_per_m * mesh_c

    dof = {
        "pinion_uz": pu, "pinion_tx": ptx, "pinion_ty": pty,
        "gear_uz": gu, "gear_tx": gtx, "gear_ty": gty, "gear_theta": gear_theta,
        "c3": node_dofs(c3_node)[0], "c4": node_dofs(c4_node)[0],
        "motor": motor, "load": load, "housing": housing,
    }
    if concept2:
        dof["gear_body"] = gear_body
    names = []
    for n in range(n_nodes):
        shaft = "drv" if n < n_per else "dvn"
        k = n % n_per + 1
        names += [f"{shaft}{k}.uz", f"{shaft}{k}.tx", f"{shaft}{k}.ty"]
    names += ["motor.ty", "load.ty", "housing.uz"] + (["gear_body.ty"] if concept2 else [])
    if rigid:
        names += ["housing.rx", "housing.ry"]
        dof.update(housing_rx=hdofs[1], housing_ry=hdofs[2])
    points = {}
    # the housing under the concept-3 and -4 actuators takes their reaction (variant "reaction")
    under = {f"housing.under_{c}": (lay.shaft_x_m[1], x_dvn[n % n_per] - lay.centre_y_m)
             for c, n in (("c3", c3_node), ("c4", c4_node))}
    for name, xy in {**lay.points(), **under}.items():       # the point housing: every point is its one DOF
        row = np.zeros(N)
        row[list(hdofs)] = point_row(*xy)[:len(hdofs)]
        points[name] = row
    M = 0.5 * (M + M.T)
    K = 0.5 * (K + K.T)
    return RotorModel(params=p, M=M, K=K, dof=dof, dof_names=tuple(names), mesh_c=mesh_c,
                      te_force=te_force, concept2=concept2,
                      node_x_m={"driving": x_drv, "driven": x_dvn}, housing_dofs=hdofs, points=points,
                      housing_layout=lay,
                      bearings={b: node_dofs(n)[:2] for b, n in bearing_nodes.items()})


def concept_vector(model: RotorModel, concept: str, variant: str = "single") -> np.ndarray:
    """Unit actuation vector f of a concept (docs/concepts.rst): generalised force per N (or N m)."""
    if concept not in CONCEPTS:
        raise PlantInputError(f"concept: unknown concept {concept!r}; allowed: {', '.join(CONCEPTS)}",
                              parameter="concept")
    if variant not in VARIANTS:
        raise PlantInputError(f"variant: unknown variant {variant!r}; allowed: {', '.join(VARIANTS)}",
                              parameter="variant")
    if (concept == "c2") != model.concept2:
        raise PlantInputError("concept: c2 needs the 76-DOF model (build_rotor(concept2=True)) and the others the 75-DOF one",
                              parameter="concept")
    f = np.zeros(model.n_dof)
    d = model.dof
    if concept == "c1_torque":
        f[d["gear_ty"]] = 1.0
    elif concept == "c1_force":
        f[d["gear_uz"]] = 1.0
    elif concept == "c2":
        f[d["gear_body"]] = 1.0
        f[d["gear_ty"]] = -1.0
    else:
        f[d[concept]] = 1.0
        if variant == "reaction":
            f -= model.points[f"housing.under_{concept}"]
    return f


def modal_plant(params: RotorParams, concept, variant: str = "single", extra_outputs=()) -> ModalPlant:
    """The rotor as a ModalPlant with inputs ("te", *concepts) and outputs ("housing", actuator(s), extras).

    ``concept``: one concept name, or a tuple of concepts actuated together (c2 only alone: it has its
    own 76-DOF model). Input "te": transmission error in metres (b = Phi^T K_m c); input per concept:
    actuator force in N (torque in N m for c1_torque and c2) along the concept's unit vector f.
    Output "housing": housing u_z in m; then, for a single concept, "actuator": f^T x, the displacement
    (or rotation, or relative rotation) conjugate to the actuator input, or for several "actuator:<c>"
    per concept; then each ``extra_outputs`` by name (a DOF of ``RotorModel.dof_names``, e.g. "dvn4.uz",
    the driven shaft's outboard bearing, or a housing point of ``RotorModel.points``, e.g.
    "housing.dvn_out" above it), as further sensors.
    """
    concepts = (concept,) if isinstance(concept, str) else tuple(concept)
    if not concepts:
        raise PlantInputError("concept: give at least one concept", parameter="concept")
    if len(set(concepts)) != len(concepts):
        raise PlantInputError(f"concept: the concepts must be distinct, got {concepts}", parameter="concept")
    if "c2" in concepts and len(concepts) > 1:
        raise PlantInputError("concept: c2 has its own 76-DOF plant and cannot be combined with other concepts",
                              parameter="concept")
    model = build_rotor(params, concept2=(concepts[0] == "c2"))
    fv = [concept_vector(model, c, variant) for c in concepts]
    ms = rotor_modes(model)
    h = np.zeros(model.n_dof)
    h[model.dof["housing"]] = 1.0
    rows, names = [h @ ms.phi], ["housing"]
    for c, f in zip(concepts, fv):
        rows.append(f @ ms.phi)
        names.append("actuator" if len(concepts) == 1 else f"actuator:{c}")
    for nm in extra_outputs:
        rows.append(output_row(model, nm) @ ms.phi)
        names.append(nm)
    b = np.column_stack([ms.phi.T @ model.te_force] + [ms.phi.T @ f for f in fv])
    return ModalPlant(omega_rad_s=ms.omega_rad_s, zeta=ms.zeta, b_modal=b, c_disp=np.vstack(rows),
                      input_names=("te",) + concepts, output_names=tuple(names),
                      labels=tuple(mode_labels(model, ms)))


def output_row(model: RotorModel, name: str) -> np.ndarray:
    """(N,) row giving the displacement of output ``name``: a DOF name or a housing point name."""
    if name in model.points:
        return model.points[name]
    if name not in model.dof_names:
        pts = ", ".join(p for p in model.points if not p.startswith("housing.under_"))
        raise PlantInputError(f"extra_outputs: unknown output DOF {name!r}; allowed: the rotor's DOF names, e.g. dvn4.uz "
                              f"(driven-shaft outboard bearing), dvn9.uz (the concept-4 node), or a housing point: "
                              f"{pts}", parameter="extra_outputs")
    row = np.zeros(model.n_dof)
    row[model.dof_names.index(name)] = 1.0
    return row


def rotor_modes(model: RotorModel) -> ModalSolution:
    """The model's modes with its damping: ``modal_damping`` on every elastic mode, except that with
    housing mounts the modes whose kinetic energy lies mostly (> 1/2) in the housing, the modes the
    mounts make, get ``housing.mount_damping`` (docs/housing.rst)."""
    ms = modal_solution(model.M, model.K, model.params.modal_damping)
    h = model.params.housing
    if not h.has_mounts:
        return ms
    in_housing = energy_fractions(model, ms.phi)["housing"] > 0.5
    zeta = np.where(in_housing & (ms.omega_rad_s > 0), h.mount_damping, ms.zeta)
    return ModalSolution(omega_rad_s=ms.omega_rad_s, phi=ms.phi, zeta=zeta)


# ---------------------------------------------------------------- mode labels
def energy_fractions(model: RotorModel, phi: np.ndarray) -> dict:
    """Per-mode kinetic-energy fractions by group and the strain-energy fraction in the mesh.

    Groups: torsion (all theta_y and motor/load/gear body), bending of the driving shaft (u_z,
    theta_x of its nodes), bending of the driven shaft, housing.
    """
    N = model.n_dof
    names = model.dof_names
    groups = {"torsion": np.zeros(N, bool), "bending driving": np.zeros(N, bool),
              "bending driven": np.zeros(N, bool), "housing": np.zeros(N, bool)}
    for i, nm in enumerate(names):
        if nm.endswith(".ty"):
            groups["torsion"][i] = True
        elif nm.startswith("drv"):
            groups["bending driving"][i] = True
        elif nm.startswith("dvn"):
            groups["bending driven"][i] = True
        elif nm.startswith("housing"):
            groups["housing"][i] = True
    Mphi = model.M @ phi
    ke = phi * Mphi  # elementwise: contribution of each DOF row to phi^T M phi (sums to 1 per mode)
    out = {g: ke[mask].sum(axis=0) for g, mask in groups.items()}
    strain_total = np.einsum("im,ij,jm->m", phi, model.K, phi)
    strain_mesh = model.params.mesh_k_n_per_m * (model.mesh_c @ phi) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        out["mesh strain"] = np.where(strain_total > 1e-12 * strain_total.max(), strain_mesh / strain_total, 0.0)
    return out


def mode_labels(model: RotorModel, ms) -> list:
    """A short label per mode: rigid roll, mesh, torsion (gear pair / drive line), bending of which shaft, housing."""
    fr = energy_fractions(model, ms.phi)
    labels = []
    d = model.dof
    for m in range(ms.phi.shape[1]):
        if ms.omega_rad_s[m] == 0.0:
            labels.append("rigid-body roll")
            continue
        if fr["mesh strain"][m] > 0.5:
            labels.append("mesh (gear pair out of phase)")
            continue
        kin = {g: fr[g][m] for g in ("torsion", "bending driving", "bending driven", "housing")}
        order = sorted(kin, key=kin.get, reverse=True)
        lab = order[0]
        if lab == "torsion":
            tg = ms.phi[d["gear_theta"], m]
            tp = ms.phi[d["pinion_ty"], m]
            ends = abs(ms.phi[d["motor"], m]) + abs(ms.phi[d["load"], m])
            if abs(tg) + abs(tp) > ends and tg * tp < 0:
                lab = "torsion, gear pair (theta_g ~ -theta_p)"
            else:
                lab = "torsion, drive line"
        elif lab == "housing":
            lab = _housing_label(model, ms.phi[:, m])
        if kin[order[1]] > 0.25:
            lab += f" + {order[1]}"
        labels.append(lab)
    return labels


def _housing_label(model: RotorModel, phi_m: np.ndarray) -> str:
    """"housing bounce", or for the rigid housing the motion with most of its kinetic energy."""
    hd = model.housing_dofs
    if len(hd) == 1:
        return "housing bounce"
    ke = phi_m[list(hd)] * (model.M[np.ix_(hd, hd)] @ phi_m[list(hd)])
    return ("housing bounce", "housing rocking about x", "housing rocking about y")[int(np.argmax(ke))]
