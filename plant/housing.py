"""The gearbox housing of the rotor model: a point mass (the paper's) or a rigid body (docs/housing.rst).

Axes as in docs/rotor.rst: y along the shafts (a node's y is its distance from its coupling end, both
shafts in the same +y sense), z the mesh line of action, x across, from the driving (pinion) shaft at
x = -(R_g + R_p)/2 to the driven (gear) shaft at x = +(R_g + R_p)/2. The rigid housing's DOFs are the
bounce u_z of its centre of mass and the rotations phi_x (about x) and phi_y (about y); a housing
point at (x, y), measured from the centre of mass, moves w = u_z + y phi_x - x phi_y along z. SI units.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.errors import PlantInputError

MODELS = ("point", "rigid")
BODIES = ("shell", "solid")
# the four bearings in the order the rotor assembles them: (shaft, which, node key)
BEARINGS = ("drv_out", "drv_in", "dvn_out", "dvn_in")


@dataclass(frozen=True)
class HousingParams:
    """The housing's model, geometry and optional mounts (scenario section [housing]). Defaults: the
    paper's 1-DOF housing; the geometry and mounts matter only with ``model = "rigid"`` (the mounts act
    on the point housing too, on its one DOF). Its mass is ``rotor.housing_mass_kg``."""

    model: str = "point"              # "point" (1 DOF, the paper) or "rigid" (u_z, phi_x, phi_y)
    body: str = "shell"               # inertia of a thin-walled ("shell") or a solid box
    length_x_m: float = 0.20          # outer dimension across the shafts
    length_y_m: float = 0.20          # outer dimension along the shafts
    length_z_m: float = 0.20          # outer dimension along the line of action
    cm_offset_x_m: float = 0.0        # centre of mass from the bearing layout's centre, along x
    cm_offset_y_m: float = 0.0        # ... along y
    mount_k_n_per_m: float = 0.0      # z stiffness of each foot to ground; 0 = no mounts (the paper)
    mount_x_m: tuple = (-0.1, 0.1, -0.1, 0.1)   # feet x, from the centre of mass
    mount_y_m: tuple = (-0.1, -0.1, 0.1, 0.1)   # feet y, from the centre of mass
    mount_damping: float = 0.02       # modal damping of the housing modes when there are mounts

    @property
    def rigid(self) -> bool:
        return self.model == "rigid"

    @property
    def has_mounts(self) -> bool:
        return self.mount_k_n_per_m > 0


def check_housing(h: HousingParams) -> None:
    """Choices, positive dimensions and one y per foot x; a PlantInputError naming the field."""
    if not isinstance(h, HousingParams):
        raise PlantInputError(f"housing: expected a plant.housing.HousingParams, got {type(h).__name__}",
                              parameter="housing")
    if h.model not in MODELS:
        raise PlantInputError(f"housing.model must be one of {', '.join(MODELS)}, got {h.model!r}",
                              parameter="housing.model")
    if h.body not in BODIES:
        raise PlantInputError(f"housing.body must be one of {', '.join(BODIES)}, got {h.body!r}",
                              parameter="housing.body")
    for name in ("length_x_m", "length_y_m", "length_z_m"):
        if not getattr(h, name) > 0:
            raise PlantInputError(f"housing.{name} must be > 0, got {getattr(h, name)!r}", parameter=f"housing.{name}")
    if len(h.mount_x_m) != len(h.mount_y_m) or not h.mount_x_m:
        raise PlantInputError(f"housing.mount_y_m must give one y per foot of housing.mount_x_m ({len(h.mount_x_m)} "
                              f"feet), got {len(h.mount_y_m)}", parameter="housing.mount_y_m")
    if h.mount_k_n_per_m < 0:
        raise PlantInputError(f"housing.mount_k_n_per_m must be >= 0, got {h.mount_k_n_per_m!r}",
                              parameter="housing.mount_k_n_per_m")


def box_inertias(mass_kg: float, lx_m: float, ly_m: float, lz_m: float, body: str = "shell") -> tuple:
    """(I_x, I_y) [kg m^2] of a box of outer dimensions lx, ly, lz about the axes through its centre.

    "solid": uniform solid box, I_x = m (ly^2 + lz^2)/12. "shell": six plates of one thickness (mass in
    proportion to area, thickness << dimensions), I_x = sigma [2 ly lz (ly^2 + lz^2)/12
    + 2 lx lz (ly^2/4 + lz^2/12) + 2 lx ly (ly^2/12 + lz^2/4)], sigma = m / (2 (lx ly + ly lz + lz lx));
    I_y the same with lx and ly exchanged. A cube shell gives 5 m a^2/18.
    """
    if body == "solid":
        return mass_kg * (ly_m ** 2 + lz_m ** 2) / 12.0, mass_kg * (lx_m ** 2 + lz_m ** 2) / 12.0
    sigma = mass_kg / (2.0 * (lx_m * ly_m + ly_m * lz_m + lz_m * lx_m))

    def about(a, b, c):     # a: the axis' own dimension; b, c the other two
        return sigma * (2 * b * c * (b ** 2 + c ** 2) / 12 + 2 * a * c * (b ** 2 / 4 + c ** 2 / 12)
                        + 2 * a * b * (b ** 2 / 12 + c ** 2 / 4))
    return about(lx_m, ly_m, lz_m), about(ly_m, lx_m, lz_m)


def point_row(x_m: float, y_m: float) -> np.ndarray:
    """(3,) map from the rigid housing's (u_z, phi_x, phi_y) to w at (x, y) from the centre of mass."""
    return np.array([1.0, float(y_m), -float(x_m)])


@dataclass(frozen=True)
class HousingLayout:
    """Where things sit on the housing, from its centre of mass [m]: each bearing (``BEARINGS`` order)
    and each foot; ``shaft_x_m`` = (driving, driven) shaft x; ``centre_y_m``: the centre of mass in the
    shafts' y (from the coupling ends)."""

    bearing_xy_m: dict
    foot_xy_m: tuple
    shaft_x_m: tuple
    centre_y_m: float

    def points(self) -> dict:
        """Named housing points -> (x, y): "housing.<bearing>" above each bearing, "housing.centre",
        "housing.foot<i>" (1-based) at each foot."""
        pts = {f"housing.{b}": xy for b, xy in self.bearing_xy_m.items()}
        pts["housing.centre"] = (0.0, 0.0)
        pts.update({f"housing.foot{i + 1}": xy for i, xy in enumerate(self.foot_xy_m)})
        return pts


def layout(h: HousingParams, bearing_y_m: dict, centre_distance_m: float) -> HousingLayout:
    """The housing layout for bearings at shaft positions ``bearing_y_m`` (name -> y from the coupling
    ends) and shafts ``centre_distance_m`` = R_g + R_p apart along x."""
    ys = list(bearing_y_m.values())
    y_c = 0.5 * (min(ys) + max(ys)) + h.cm_offset_y_m
    x_c = h.cm_offset_x_m
    xs = (-0.5 * centre_distance_m, 0.5 * centre_distance_m)
    bxy = {b: (xs[0 if b.startswith("drv") else 1] - x_c, y - y_c) for b, y in bearing_y_m.items()}
    feet = tuple(zip(map(float, h.mount_x_m), map(float, h.mount_y_m)))
    return HousingLayout(bearing_xy_m=bxy, foot_xy_m=feet, shaft_x_m=(xs[0] - x_c, xs[1] - x_c), centre_y_m=y_c)


def housing_mass_matrix(h: HousingParams, mass_kg: float) -> np.ndarray:
    """(n, n) housing mass matrix, n = 1 (point) or 3 (rigid: diag(m, I_x, I_y), principal axes at the
    centre of mass)."""
    if not h.rigid:
        return np.array([[mass_kg]])
    ix, iy = box_inertias(mass_kg, h.length_x_m, h.length_y_m, h.length_z_m, h.body)
    return np.diag([mass_kg, ix, iy])


def mount_stiffness(h: HousingParams) -> np.ndarray:
    """(n, n) stiffness of the feet to ground on the housing's DOFs: sum of k T_f^T T_f."""
    n = 3 if h.rigid else 1
    K = np.zeros((n, n))
    if not h.has_mounts:
        return K
    for x, y in zip(h.mount_x_m, h.mount_y_m):
        t = point_row(x, y)[:n]
        K += h.mount_k_n_per_m * np.outer(t, t)
    return K


@dataclass(frozen=True)
class HousingReactions:
    """What the bearings put on the housing for a displacement vector of the rotor [N, N m].

    ``bearing_force_n``: bearing -> z force on the housing, K_b (u_shaft - w_housing);
    ``tilt_moment_nm``: bearing -> K_btheta (theta_x - phi_x), on the housing (rigid) or on ground
    (point); ``net_force_n`` = sum F_b; ``couple_nm`` = sum x_b F_b (the mesh couple, about y through the
    centre of mass, positive turning +z towards +x); ``moment_x_nm`` = sum (y_b F_b + M_b) (zero-tilt
    part only for the point housing); ``generalised_n``: the forces on the housing's DOFs, (F,) or
    (F, moment_x, -couple) on (u_z, phi_x, phi_y)."""

    bearing_force_n: dict
    tilt_moment_nm: dict
    net_force_n: float
    couple_nm: float
    moment_x_nm: float
    generalised_n: np.ndarray

    def __repr__(self):
        return (f"HousingReactions(net_force_n={self.net_force_n:.6g}, couple_nm={self.couple_nm:.6g}, "
                f"moment_x_nm={self.moment_x_nm:.6g})")


def housing_reactions(model, x) -> HousingReactions:
    """The bearing reactions on the housing of ``model`` (a plant.rotor.RotorModel) at displacements
    ``x`` (N,) [m, rad], summed bearing by bearing (independent of the assembled K)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (model.n_dof,):
        raise PlantInputError(f"x: expected shape ({model.n_dof},), got {x.shape}", parameter="x")
    p = model.params
    hd = list(model.housing_dofs)
    rigid = len(hd) == 3
    F, Mt = {}, {}
    for b, (u, tx) in model.bearings.items():
        w = model.points[f"housing.{b}"] @ x
        F[b] = p.bearing_k_n_per_m * (x[u] - w)
        Mt[b] = p.bearing_tilt_k_nm_per_rad * (x[tx] - (x[hd[1]] if rigid else 0.0))
    xy = model.housing_layout.bearing_xy_m
    net = sum(F.values())
    couple = sum(xy[b][0] * F[b] for b in F)
    mx = sum(xy[b][1] * F[b] + (Mt[b] if rigid else 0.0) for b in F)
    gen = np.array([net, mx, -couple]) if rigid else np.array([net])
    return HousingReactions(bearing_force_n=F, tilt_moment_nm=Mt, net_force_n=float(net), couple_nm=float(couple),
                            moment_x_nm=float(mx), generalised_n=gen)
