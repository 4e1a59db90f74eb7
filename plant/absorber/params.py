"""Parameters of the gear pair + radially sliding absorber (Jin et al. 2022): :class:`AbsorberParams`
(SI, defaults from Tables 1-2 with the readings of docs/absorber.rst) and the model names."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from plant.errors import PlantInputError

MODELS = ("eq2", "paper")


def _check_model(model):
    if model not in MODELS:
        raise PlantInputError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")


# ------------------------------------------------------------------------------------------------
# parameters
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AbsorberParams:
    """Parameters of the gear pair + absorber, SI units (defaults: Tables 1-2 of the paper with the
    readings of docs/absorber.rst; base radii for a 25° pressure angle, assumption 3).

    Slow-flow constants ``xi1_slow``, ``epsilon``, ``a10`` are nondimensional.
    """

    ip_kg_m2: float = 43.52e-6             # Table 1 row "Meshing damping (kg mm^2)", assumption 1
    ig_kg_m2: float = 212.96e-6
    rp_m: float = 2.5e-3 * 20 * math.cos(math.radians(25.0)) / 2.0   # 22.658 mm
    rg_m: float = 2.5e-3 * 30 * math.cos(math.radians(25.0)) / 2.0   # 33.987 mm
    m_kg: float = 0.020                    # Table 2
    r_m: float = 0.030                     # Table 2 "eccentricity"
    k0_n_per_m: float = 6.89e7             # Table 1, assumption 2
    k1_n_per_m: float = 0.0                # Eq. (5): 3.121e7 in the time-varying cases
    omega_mesh_rad_s: float = 16000.0      # zp * 800 rad/s, assumption 4
    phi_k_rad: float = 0.0
    cm_n_s_per_m: float = 0.2              # Table 1
    k_n_per_m: float = 2.32e7              # Sec. 4.1, assumption 13
    c_n_s_per_m: float = 9.5               # Sec. 4.2.2 (ξ2 = 0.007)
    tg_n_m: float = 100.0                  # Sec. 4.1
    omega_p_rad_s: float = 800.0           # pinion speed, assumption 5
    e0_m: float = 0.0                      # transmission error, Eq. (57)
    e1_m: float = 0.0
    phi_e_rad: float = 0.0
    xi1_slow: float = 5e-4                 # Sec. 4.2.2, assumption 7
    epsilon: float = 0.02                  # Sec. 3.3
    a10: float = 1e-4                      # Sec. 3.3

    def __post_init__(self):
        for name, val in self.__dict__.items():
            if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val):
                raise PlantInputError(f"{name} must be a finite number, got {val!r}")
        for name in ("ip_kg_m2", "ig_kg_m2", "rp_m", "rg_m", "m_kg", "r_m", "k0_n_per_m",
                     "k_n_per_m", "epsilon", "a10"):
            if getattr(self, name) <= 0.0:
                raise PlantInputError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("k1_n_per_m", "omega_mesh_rad_s", "cm_n_s_per_m", "c_n_s_per_m",
                     "omega_p_rad_s", "e1_m", "xi1_slow"):
            if getattr(self, name) < 0.0:
                raise PlantInputError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.k1_n_per_m >= self.k0_n_per_m:
            raise PlantInputError("k1_n_per_m must be < k0_n_per_m (mesh stiffness would become negative)",
                                  parameter="k1_n_per_m")

    def with_(self, **kw) -> "AbsorberParams":
        """A copy with some fields replaced."""
        return replace(self, **kw)

    # derived quantities, SI
    @property
    def ig_star_kg_m2(self) -> float:
        """Ig* = Ig + m r^2, kg m^2."""
        return self.ig_kg_m2 + self.m_kg * self.r_m ** 2

    @property
    def d_kg_m4(self) -> float:
        """D = Ip Rg^2 + Ig* Rp^2, kg m^4."""
        return self.ip_kg_m2 * self.rg_m ** 2 + self.ig_star_kg_m2 * self.rp_m ** 2

    @property
    def me_kg(self) -> float:
        """Equivalent LOA mass Ip Ig*/D, kg."""
        return self.ip_kg_m2 * self.ig_star_kg_m2 / self.d_kg_m4

    @property
    def mbar(self) -> float:
        """Mbar = Ip Rg^2/D (the paper's M), nondimensional."""
        return self.ip_kg_m2 * self.rg_m ** 2 / self.d_kg_m4

    @property
    def omega_g_rad_s(self) -> float:
        """Nominal gear speed Ω = Rp ω/Rg, rad/s."""
        return self.rp_m * self.omega_p_rad_s / self.rg_m

    @property
    def tp_balanced_n_m(self) -> float:
        """Driving torque Tp = Tg Rp/Rg that leaves no net torque on the rigid mode, N m."""
        return self.tg_n_m * self.rp_m / self.rg_m
