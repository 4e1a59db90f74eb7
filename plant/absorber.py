"""Gear pair with a radially sliding internal-resonance absorber (Jin, Bian, Tian, Gao, Machines 2022,
10, 269), following ``shared/spec/absorber.md`` (the spec wins where the paper is wrong).

Two models:

* ``eq2`` (default): the consistent Lagrangian Eq. (2), 3 DOF [θp, θg, x], free pinion driven by a
  torque (or a prescribed pinion angle), absorber free or locked at x ≡ 0 ("without absorber").
* ``paper``: the paper's reduced Eqs. (12)-(13) (prescribed pinion kinematics θg' = Ω + y2'/Mbar).

Mesh force (sign convention): F = km(t) (delta − e(t)) + cm (delta' − e'(t)) along the line of
action, delta = Rp θp − Rg θg, km = k0 + k1 cos(ωm t), e = e0 + e1 sin(ωm t). A positive e reduces
the compression (delta = e is force-free).

Units: SI throughout (kg, m, s, N, rad, rad/s). Slow-flow quantities are nondimensional
(τ = ω1 t, T1 = ε τ, x̂ = x/r) and say so.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from plant import _absorber_kernels as _k

MODELS = ("eq2", "paper")


# ------------------------------------------------------------------------------------------------
# parameters
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AbsorberParams:
    """Parameters of the gear pair + absorber, SI units (defaults: Tables 1-2 of the paper with the
    readings of absorber.md (d); base radii for a 25° pressure angle, assumption 3).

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
                raise ValueError(f"{name} must be a finite number, got {val!r}")
        for name in ("ip_kg_m2", "ig_kg_m2", "rp_m", "rg_m", "m_kg", "r_m", "k0_n_per_m",
                     "k_n_per_m", "epsilon", "a10"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("k1_n_per_m", "omega_mesh_rad_s", "cm_n_s_per_m", "c_n_s_per_m",
                     "omega_p_rad_s", "e1_m", "xi1_slow"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.k1_n_per_m >= self.k0_n_per_m:
            raise ValueError("k1_n_per_m must be < k0_n_per_m (mesh stiffness would become negative)")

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


# ------------------------------------------------------------------------------------------------
# modal constants and design
# ------------------------------------------------------------------------------------------------
def omega1_rad_s(p: AbsorberParams, km_n_per_m: float | None = None) -> float:
    """Torsional natural frequency ω1 = sqrt(km D/(Ip Ig*)) (Eq. 50, Rp^2 in place of the typo), rad/s."""
    km = p.k0_n_per_m if km_n_per_m is None else km_n_per_m
    return math.sqrt(km / p.me_kg)


def tuned_k_n_per_m(p: AbsorberParams) -> float:
    """Absorber stiffness tuned to 1:1 internal resonance, k = m ω1^2 (Eq. 51), N/m."""
    return p.m_kg * omega1_rad_s(p) ** 2


def c_for_xi2(p: AbsorberParams, xi2: float) -> float:
    """Absorber damping c = 2 m ω2 ξ2 (ω2 = sqrt(k/m)), N s/m."""
    return 2.0 * p.m_kg * math.sqrt(p.k_n_per_m / p.m_kg) * xi2


def modal_constants(p: AbsorberParams, model: str = "paper") -> dict:
    """Modal and slow-flow constants (absorber.md (b), (c)).

    SI: ``omega1_rad_s``, ``omega2_rad_s``, ``k_tuned_n_per_m``, ``c_n_s_per_m`` (c for ξ2 = 0.007 is
    ``c_xi2_0p007_n_s_per_m``), ``kappa_phys_rad_s``, ``omega_g_rad_s``. Nondimensional: ``xi1``
    (from cm), ``xi2`` (from c), ``mbar``, ``mu`` = Ω/ω1, ``mu_hat`` = μ/ε, ``P``, ``Q``, ``kappa``,
    ``v`` (at σ = 0, ω̂2 = 1). ``model`` selects Q = μ̂/(Mbar ω̂2) (paper) or μ̂/ω̂2 (eq2).
    """
    _check_model(model)
    w1 = omega1_rad_s(p)
    w2 = math.sqrt(p.k_n_per_m / p.m_kg)
    mu = p.omega_g_rad_s / w1
    P, Q = slowflow_pq(p, model, 0.0)
    kappa = math.sqrt(P * Q)
    return {
        "model": model,
        "omega1_rad_s": w1,
        "omega1_k0_6p67e7_rad_s": omega1_rad_s(p, 6.67e7),
        "omega2_rad_s": w2,
        "omega_clamped_pinion_rad_s": math.sqrt(p.k0_n_per_m * p.rg_m ** 2 / p.ig_star_kg_m2),
        "k_tuned_n_per_m": tuned_k_n_per_m(p),
        "k_n_per_m": p.k_n_per_m,
        "c_n_s_per_m": p.c_n_s_per_m,
        "c_xi2_0p007_n_s_per_m": 2.0 * p.m_kg * w2 * 0.007,
        "xi1": p.cm_n_s_per_m / (2.0 * w1 * p.me_kg),
        "xi1_slow": p.xi1_slow,
        "xi2": p.c_n_s_per_m / (2.0 * p.m_kg * w2),
        "ig_star_kg_m2": p.ig_star_kg_m2,
        "me_kg": p.me_kg,
        "mbar": p.mbar,
        "omega_g_rad_s": p.omega_g_rad_s,
        "mu": mu,
        "mu_hat": mu / p.epsilon,
        "epsilon": p.epsilon,
        "P": P,
        "Q": Q,
        "kappa": kappa,
        "kappa_phys_rad_s": p.epsilon * w1 * kappa,
        "v": P / Q,
        "detuning_rad_s": w2 - w1,
        "rp_m": p.rp_m,
        "rg_m": p.rg_m,
        "tp_balanced_n_m": p.tp_balanced_n_m,
    }


def static_offsets(p: AbsorberParams, omega_g_rad_s: float | None = None) -> tuple[float, float]:
    """Static values at steady gear speed Ω: (x_s, delta_s) in m.

    x_s = m r Ω^2/(k − m Ω^2) (centrifugal offset), delta_s = Tg/(Rg k0) + e0 (mesh deflection)."""
    w = p.omega_g_rad_s if omega_g_rad_s is None else omega_g_rad_s
    den = p.k_n_per_m - p.m_kg * w ** 2
    if den <= 0.0:
        raise ValueError("absorber spring too soft: k <= m Ω^2 (no static offset)")
    return p.m_kg * p.r_m * w ** 2 / den, p.tg_n_m / (p.rg_m * p.k0_n_per_m) + p.e0_m


def linear_frequencies(p: AbsorberParams, locked: bool = False) -> np.ndarray:
    """Undamped linearised frequencies (rad/s) of Eq. (2) about steady rotation, km = k0.

    Locked: [ω1]. Free: the split pair about ω1, roots of
    ω^4 − (a + g + b e) ω^2 + a g = 0, with a = k0 (Rp^2/Ip + Rg^2/J), J = Ig + m (r + x_s)^2,
    g = (k − mΩ^2)/m + 4 m (r+x_s)^2 Ω^2/Jt, Jt = J + Ip Rg^2/Rp^2, b = 2 m (r+x_s) Ω Rg/J,
    e = 2 (r+x_s) Ω Rg Ip/(Rp^2 Jt) (the rigid mode eliminated through L = const).
    """
    if locked:
        return np.array([omega1_rad_s(p)])
    xs, _ = static_offsets(p)
    rs = p.r_m + xs
    w = p.omega_g_rad_s
    J = p.ig_kg_m2 + p.m_kg * rs ** 2
    Jt = J + p.ip_kg_m2 * p.rg_m ** 2 / p.rp_m ** 2
    a = p.k0_n_per_m * (p.rp_m ** 2 / p.ip_kg_m2 + p.rg_m ** 2 / J)
    g = (p.k_n_per_m - p.m_kg * w ** 2) / p.m_kg + 4.0 * p.m_kg * rs ** 2 * w ** 2 / Jt
    be = (2.0 * p.m_kg * rs * w * p.rg_m / J) * (2.0 * rs * w * p.rg_m * p.ip_kg_m2 / (p.rp_m ** 2 * Jt))
    s = a + g + be
    disc = math.sqrt(s * s - 4.0 * a * g)
    return np.sqrt(np.array([(s - disc) / 2.0, (s + disc) / 2.0]))


def linearised_eigenvalues(p: AbsorberParams, model: str = "eq2", locked: bool = False,
                           rel_step: float = 1e-4) -> np.ndarray:
    """Eigenvalues (1/s) of the Jacobian of the plain-Python RHS about the steady state (km = k0,
    cm and c as in ``p``), by central differences. Includes the rigid-mode zeros for eq2."""
    _check_model(model)
    q = p.with_(k1_n_per_m=0.0, e1_m=0.0)
    y0 = initial_state(q, "static", model=model, locked=locked)
    pv = param_vector(q, model=model, locked=locked)
    f = rhs_eq2_reference if model == "eq2" else rhs_paper_reference
    idx = _free_indices(model, locked)
    n = len(idx)
    jac = np.zeros((n, n))
    # steps: rel_step x (1 mm of LOA or radial motion; velocities x ω1), well inside the linear range
    w1 = omega1_rad_s(q)
    if model == "eq2":
        scale = np.array([1e-3 / q.rp_m, 1e-3 / q.rg_m, 1e-3, w1 * 1e-3 / q.rp_m, w1 * 1e-3 / q.rg_m, w1 * 1e-3])
    else:
        scale = np.array([1e-3 * q.mbar / q.rg_m, 1e-3, w1 * 1e-3 * q.mbar / q.rg_m, w1 * 1e-3])
    for jj, j in enumerate(idx):
        hj = rel_step * scale[j]
        yp = y0.copy()
        ym = y0.copy()
        yp[j] += hj
        ym[j] -= hj
        jac[:, jj] = (f(0.0, yp, pv)[idx] - f(0.0, ym, pv)[idx]) / (2.0 * hj)
    return np.linalg.eigvals(jac)


def _free_indices(model, locked):
    if model == "eq2":
        return [0, 1, 3, 4] if locked else [0, 1, 2, 3, 4, 5]
    return [0, 2] if locked else [0, 1, 2, 3]


def _check_model(model):
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; expected one of {', '.join(MODELS)}")


# ------------------------------------------------------------------------------------------------
# state, parameter vector, invariants
# ------------------------------------------------------------------------------------------------
STATE_NAMES = {"eq2": ("phi_p_rad", "phi_g_rad", "x_m", "phi_p_dot_rad_s", "phi_g_dot_rad_s", "x_dot_m_s"),
               "paper": ("y2_rad", "x_m", "y2_dot_rad_s", "x_dot_m_s")}


def param_vector(p: AbsorberParams, *, model: str = "eq2", locked: bool = False,
                 drive: str = "torque", w_ref_rad_s: float | None = None, t_ramp_s: float = 0.0,
                 tp_n_m: float | None = None, pulse_n_m: float = 0.0, pulse_end_s: float = 0.0) -> np.ndarray:
    """The kernel's parameter vector (layout in ``plant._absorber_kernels``), SI.

    drive: ``torque`` (free pinion, Tp = ``tp_n_m``, default Tg Rp/Rg, plus ``pulse_n_m`` for
    t < ``pulse_end_s``) or ``prescribed`` (θp ramps 0 -> ω in ``t_ramp_s`` then stays at ω).
    ``w_ref_rad_s``: pinion speed of the perturbation frame (default ω for torque drive).
    """
    _check_model(model)
    if drive not in ("torque", "prescribed"):
        raise ValueError(f"unknown drive {drive!r}; expected torque or prescribed")
    v = np.zeros(_k.NPAR)
    v[_k.IP] = p.ip_kg_m2
    v[_k.IG] = p.ig_kg_m2
    v[_k.MA] = p.m_kg
    v[_k.RA] = p.r_m
    v[_k.RP] = p.rp_m
    v[_k.RG] = p.rg_m
    v[_k.K0] = p.k0_n_per_m
    v[_k.K1] = p.k1_n_per_m
    v[_k.WM] = p.omega_mesh_rad_s
    v[_k.PHIK] = p.phi_k_rad
    v[_k.CM] = p.cm_n_s_per_m
    v[_k.KA] = p.k_n_per_m
    v[_k.CA] = p.c_n_s_per_m
    v[_k.TP] = p.tp_balanced_n_m if tp_n_m is None else tp_n_m
    v[_k.TG] = p.tg_n_m
    v[_k.E0] = p.e0_m
    v[_k.E1] = p.e1_m
    v[_k.PHIE] = p.phi_e_rad
    v[_k.WREF] = p.omega_p_rad_s if w_ref_rad_s is None else w_ref_rad_s
    v[_k.LOCK] = 1.0 if locked else 0.0
    v[_k.DRIVE] = 1.0 if drive == "prescribed" else 0.0
    v[_k.TRAMP] = t_ramp_s
    v[_k.WDRIVE] = p.omega_p_rad_s
    v[_k.TPULSE] = pulse_n_m
    v[_k.TPULSE_END] = pulse_end_s
    v[_k.ME] = p.me_kg
    v[_k.MBAR] = p.mbar
    v[_k.OMG] = p.omega_g_rad_s
    return v


def initial_state(p: AbsorberParams, kind: str = "static", *, model: str = "eq2", locked: bool = False,
                  kick_m: float = 0.0, rest: bool = False) -> np.ndarray:
    """Initial state (SI) in the perturbation frame of ``param_vector`` (w_ref = ω unless ``rest``).

    kind ``static``: delta = delta_s, x = x_s (x = 0 if locked); ``unloaded``: delta = 0, x = 0.
    ``kick_m`` adds to delta with the rigid coordinate y1 unchanged. ``rest`` (eq2 only): both gears
    at rest, for a frame with w_ref = 0.
    """
    _check_model(model)
    if kind not in ("static", "unloaded"):
        raise ValueError(f"unknown initial state {kind!r}; expected static or unloaded")
    if kind == "static":
        xs, ds = static_offsets(p, 0.0 if rest else None)
    else:
        xs, ds = 0.0, 0.0
    if locked:
        xs = 0.0
    d = ds + kick_m
    if model == "paper":
        return np.array([-(p.mbar / p.rg_m) * d, xs, 0.0, 0.0])
    dphp = d * p.ig_star_kg_m2 * p.rp_m / p.d_kg_m4
    dphg = -d * p.ip_kg_m2 * p.rg_m / p.d_kg_m4
    y = np.array([dphp, dphg, xs, 0.0, 0.0, 0.0])
    if rest:
        y[3] = 0.0
        y[4] = 0.0
    return y


def _absolute(p, t, y, w_ref):
    t = np.asarray(t, dtype=float)
    y = np.atleast_2d(y)
    thp = w_ref * t + y[..., 0]
    thg = p.rp_m / p.rg_m * w_ref * t + y[..., 1]
    thpd = w_ref + y[..., 3]
    thgd = p.rp_m / p.rg_m * w_ref + y[..., 4]
    return thp, thg, y[..., 2], thpd, thgd, y[..., 5]


def energy(p: AbsorberParams, t, y, *, w_ref_rad_s: float | None = None, tp_n_m: float | None = None):
    """H = T + V − Tp θp + Tg θg (J) of Eq. (2) with km = k0, e = e0; conserved when cm = c = 0."""
    w_ref = p.omega_p_rad_s if w_ref_rad_s is None else w_ref_rad_s
    tp = p.tp_balanced_n_m if tp_n_m is None else tp_n_m
    thp, thg, x, thpd, thgd, xd = _absolute(p, t, y, w_ref)
    T = 0.5 * p.ip_kg_m2 * thpd ** 2 + 0.5 * p.ig_kg_m2 * thgd ** 2 + 0.5 * p.m_kg * (xd ** 2 + (p.r_m + x) ** 2 * thgd ** 2)
    delta = p.rp_m * np.atleast_2d(y)[..., 0] - p.rg_m * np.atleast_2d(y)[..., 1]
    V = 0.5 * p.k0_n_per_m * (delta - p.e0_m) ** 2 + 0.5 * p.k_n_per_m * x ** 2
    return np.squeeze(T + V - tp * thp + p.tg_n_m * thg)


def angular_momentum(p: AbsorberParams, y, *, w_ref_rad_s: float | None = None):
    """Rigid-mode angular momentum L = (Rg/Rp) Ip θp' + (Ig + m (r+x)^2) θg' (kg m^2/s, gear side);
    dL/dt = (Rg/Rp) Tp − Tg."""
    w_ref = p.omega_p_rad_s if w_ref_rad_s is None else w_ref_rad_s
    _, _, x, thpd, thgd, _ = _absolute(p, 0.0, y, w_ref)
    return np.squeeze(p.rg_m / p.rp_m * p.ip_kg_m2 * thpd + (p.ig_kg_m2 + p.m_kg * (p.r_m + x) ** 2) * thgd)


# ------------------------------------------------------------------------------------------------
# plain-Python reference of the kernels (matrix form of Eq. 6; used by tests and benchmarks)
# ------------------------------------------------------------------------------------------------
def rhs_eq2_reference(t: float, y: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Eq. (6) M(x) X'' = F − C X' − K X solved with numpy, same state and parameter vector as the
    kernel (absolute θ = reference rotation + φ). Plain Python, slow: for checks only."""
    K = _k
    ip, ig, m, r, rp, rg = pv[K.IP], pv[K.IG], pv[K.MA], pv[K.RA], pv[K.RP], pv[K.RG]
    locked = pv[K.LOCK] == 1.0
    php, phg, x, phpd, phgd, xd = [float(v) for v in y]
    if pv[K.DRIVE] == 1.0:
        php, phpd, thpdd_presc = _prescribed_py(t, pv)
    if locked:
        x, xd = 0.0, 0.0
    km = pv[K.K0] + pv[K.K1] * math.cos(pv[K.WM] * t + pv[K.PHIK])
    e = pv[K.E0] + pv[K.E1] * math.sin(pv[K.WM] * t + pv[K.PHIE])
    ed = pv[K.E1] * pv[K.WM] * math.cos(pv[K.WM] * t + pv[K.PHIE])
    thgd = rp / rg * pv[K.WREF] + phgd
    q = np.array([php, phg, x])
    qd = np.array([phpd, phgd, xd])
    cm = pv[K.CM]
    Mm = np.diag([ip, ig + m * r * r, m])
    Cm = np.array([[cm * rp * rp, -cm * rp * rg, 0.0], [-cm * rp * rg, cm * rg * rg, 0.0], [0.0, 0.0, pv[K.CA]]])
    Km = np.array([[km * rp * rp, -km * rp * rg, 0.0], [-km * rp * rg, km * rg * rg, 0.0], [0.0, 0.0, pv[K.KA]]])
    tp = pv[K.TP] + (pv[K.TPULSE] if t < pv[K.TPULSE_END] else 0.0)
    # F of Eq. (6), with the (m x^2 + 2 m r x) θg'' term moved to the mass matrix; TE enters via km e, cm e'
    F = np.array([tp + rp * (km * e + cm * ed),
                  -pv[K.TG] - rg * (km * e + cm * ed) - 2.0 * m * (r + x) * xd * thgd,
                  m * (r + x) * thgd ** 2])
    Mm[1, 1] += m * x * x + 2.0 * m * r * x
    acc = np.linalg.solve(Mm, F - Cm @ qd - Km @ q)
    dy = np.array([phpd, phgd, xd, acc[0], acc[1], acc[2]])
    if pv[K.DRIVE] == 1.0:
        dy[3] = thpdd_presc
    if locked:
        dy[2] = 0.0
        dy[5] = 0.0
    return dy


def _prescribed_py(t, pv):
    K = _k
    w, tr = pv[K.WDRIVE], pv[K.TRAMP]
    if tr > 0.0 and t < tr:
        th, thd, thdd = 0.5 * w * t * t / tr, w * t / tr, w / tr
    else:
        th, thd, thdd = w * (t - 0.5 * tr), w, 0.0
    return th - pv[K.WREF] * t, thd - pv[K.WREF], thdd


def rhs_paper_reference(t: float, y: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Plain-Python RHS of Eqs. (12)-(13) written in modal form (ω1(t)^2 = km(t)/me, ξ1 from cm)."""
    K = _k
    ig, m, r, rg = pv[K.IG], pv[K.MA], pv[K.RA], pv[K.RG]
    igs = ig + m * r * r
    me, mbar, omg = pv[K.ME], pv[K.MBAR], pv[K.OMG]
    y2, x, y2d, xd = [float(v) for v in y]
    if pv[K.LOCK] == 1.0:
        x, xd = 0.0, 0.0
    km = pv[K.K0] + pv[K.K1] * math.cos(pv[K.WM] * t + pv[K.PHIK])
    w1sq = km / me
    two_xi1_w1 = pv[K.CM] / me
    e = pv[K.E0] + pv[K.E1] * math.sin(pv[K.WM] * t + pv[K.PHIE])
    ed = pv[K.E1] * pv[K.WM] * math.cos(pv[K.WM] * t + pv[K.PHIE])
    # y2'' + 2ξ1ω1 (y2' − y2e') + ω1^2 (y2 − y2e) = −(1/Ig*)[Tg + (2mrx + mx^2) y2'' + 2 m x'(x+r)(MbarΩ + y2')]
    a = 1.0 + (2.0 * m * r * x + m * x * x) / igs
    y2e = -mbar / rg * e
    y2ed = -mbar / rg * ed
    b = -two_xi1_w1 * (y2d - y2ed) - w1sq * (y2 - y2e) - (pv[K.TG] + 2.0 * m * xd * (x + r) * (mbar * omg + y2d)) / igs
    y2dd = b / a
    w2sq = pv[K.KA] / m
    two_xi2_w2 = pv[K.CA] / m
    xdd = -two_xi2_w2 * xd - w2sq * x + (omg + y2d / mbar) ** 2 * (x + r)
    if pv[K.LOCK] == 1.0:
        return np.array([y2d, 0.0, y2dd, 0.0])
    return np.array([y2d, xd, y2dd, xdd])


def rk4_reference(y0, t0, h, n_steps, pv, model="eq2"):
    """Plain-Python RK4 with the reference RHS; returns the state after each step, (n_steps+1, n)."""
    f = rhs_eq2_reference if model == "eq2" else rhs_paper_reference
    y = np.array(y0, dtype=float)
    out = [y.copy()]
    for i in range(n_steps):
        t = t0 + i * h
        k1 = f(t, y, pv)
        k2 = f(t + h / 2, y + h / 2 * k1, pv)
        k3 = f(t + h / 2, y + h / 2 * k2, pv)
        k4 = f(t + h, y + h * k3, pv)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tn = t0 + (i + 1) * h
        if model == "eq2":
            if pv[_k.DRIVE] == 1.0:
                y[0], y[3], _ = _prescribed_py(tn, pv)
            if pv[_k.LOCK] == 1.0:
                y[2] = y[5] = 0.0
        elif pv[_k.LOCK] == 1.0:
            y[1] = y[3] = 0.0
        out.append(y.copy())
    return np.array(out)


# ------------------------------------------------------------------------------------------------
# time integration
# ------------------------------------------------------------------------------------------------
def step_size(p: AbsorberParams, n_per_period: int = 128, model: str = "eq2") -> tuple[float, float]:
    """RK4 step h (s) and the highest frequency ω_max (rad/s) it resolves.

    ω_max = max(ω_high + ωm, ω2) with ω_high the upper linearised frequency (the parametric
    sidebands of km(t) sit at ω ± ωm); h = 2π/(n_per_period ω_max). Default 128 steps a period:
    for Table 1 this is h ≈ 0.98 µs.
    """
    try:
        w_hi = float(np.max(linear_frequencies(p, locked=False)))
    except ValueError:
        w_hi = omega1_rad_s(p)
    w_hi = max(w_hi, omega1_rad_s(p, p.k0_n_per_m + p.k1_n_per_m))
    wm = p.omega_mesh_rad_s if (p.k1_n_per_m > 0 or p.e1_m > 0) else 0.0
    w_max = max(w_hi + wm, math.sqrt(p.k_n_per_m / p.m_kg))
    return 2.0 * math.pi / (n_per_period * w_max), w_max


@dataclass(frozen=True)
class SimResult:
    """Output of ``simulate`` (SI). ``y`` is the state every ``save_every`` steps (names in
    ``state_names``), ``delta_m`` the LOA deflection at those instants, ``delta_min_m``/``delta_max_m``
    the extremes of delta over each block (t_s[b], t_s[b+1]] at full step resolution."""

    t_s: np.ndarray
    y: np.ndarray
    delta_m: np.ndarray
    delta_min_m: np.ndarray
    delta_max_m: np.ndarray
    h_s: float
    n_steps: int
    model: str
    locked: bool
    state_names: tuple
    pv: np.ndarray = field(repr=False)

    def amplitude_m(self, t_end_s: float, window_s: float) -> float:
        """Half peak-to-peak of delta over (t_end − window, t_end], m (block resolution)."""
        tb = self.t_s[1:]
        sel = (tb > t_end_s - window_s - 1e-12) & (tb <= t_end_s + 1e-12)
        if not np.any(sel):
            raise ValueError(f"no samples in the window ({t_end_s - window_s}, {t_end_s}] s")
        return 0.5 * (float(np.max(self.delta_max_m[sel])) - float(np.min(self.delta_min_m[sel])))

    def envelope_m(self, window_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(t_end of each window, half peak-to-peak of delta in it), m, for back-to-back windows."""
        dt = self.t_s[1] - self.t_s[0]
        nb = max(1, int(round(window_s / dt)))
        nw = len(self.delta_min_m) // nb
        lo = self.delta_min_m[: nw * nb].reshape(nw, nb).min(axis=1)
        hi = self.delta_max_m[: nw * nb].reshape(nw, nb).max(axis=1)
        return self.t_s[nb::nb][:nw], 0.5 * (hi - lo)


def simulate(p: AbsorberParams, t_end_s: float, *, model: str = "eq2", locked: bool = False,
             y0: np.ndarray | None = None, drive: str = "torque", w_ref_rad_s: float | None = None,
             t_ramp_s: float = 0.0, tp_n_m: float | None = None, pulse_n_m: float = 0.0,
             pulse_end_s: float = 0.0, h_s: float | None = None, save_every: int = 20,
             chunk_steps: int = 500_000, progress=None) -> SimResult:
    """Integrate Eq. (2) (``model='eq2'``) or Eqs. (12)-(13) (``'paper'``) from t = 0 to ``t_end_s``
    with the numba RK4 kernel. ``h_s`` defaults to ``step_size(p)[0]``; ``y0`` defaults to the static
    state. ``progress(n_done_steps)`` is called after each chunk. Returns a ``SimResult``.
    """
    _check_model(model)
    if not (math.isfinite(t_end_s) and t_end_s > 0):
        raise ValueError(f"t_end_s must be > 0, got {t_end_s!r}")
    h = step_size(p, model=model)[0] if h_s is None else float(h_s)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"h_s must be > 0, got {h_s!r}")
    if save_every < 1:
        raise ValueError("save_every must be >= 1")
    pv = param_vector(p, model=model, locked=locked, drive=drive, w_ref_rad_s=w_ref_rad_s,
                      t_ramp_s=t_ramp_s, tp_n_m=tp_n_m, pulse_n_m=pulse_n_m, pulse_end_s=pulse_end_s)
    if y0 is None:
        y0 = initial_state(p, "static", model=model, locked=locked)
    y = np.asarray(y0, dtype=float).copy()
    nstate = 6 if model == "eq2" else 4
    if y.shape != (nstate,) or not np.all(np.isfinite(y)):
        raise ValueError(f"y0 must be {nstate} finite numbers, got shape {y.shape}")
    n_steps = int(math.ceil(t_end_s / h / save_every)) * save_every
    mcode = 0 if model == "eq2" else 1
    chunk = max(save_every, (chunk_steps // save_every) * save_every)
    ts, ys, lo, hi = [np.array([0.0])], [y[None, :]], [], []
    done = 0
    t0 = 0.0
    while done < n_steps:
        n = min(chunk, n_steps - done)
        t_c, y_c, lo_c, hi_c = _k.rk4(y, t0, h, n, save_every, pv, mcode)
        ts.append(t_c[1:])
        ys.append(y_c[1:])
        lo.append(lo_c)
        hi.append(hi_c)
        y = y_c[-1].copy()
        done += n
        t0 = done * h
        if progress is not None:
            progress(n)
    t_all = np.concatenate(ts)
    y_all = np.concatenate(ys)
    if model == "eq2":
        php = y_all[:, 0]
        delta = p.rp_m * php - p.rg_m * y_all[:, 1]
    else:
        delta = -(p.rg_m / p.mbar) * y_all[:, 0]
    return SimResult(t_all, y_all, delta, np.concatenate(lo), np.concatenate(hi), h, n_steps, model,
                     locked, STATE_NAMES[model], pv)


def convergence_ratio(p: AbsorberParams, t_end_s: float, h_s: float, **kw) -> tuple[float, float, float]:
    """Step-refinement check: final states with h, h/2, h/4. Returns (err(h) − err(h/2) ratio
    |y_h − y_h2| / |y_h2 − y_h4|, |y_h − y_h2|, |y_h2 − y_h4|) on the scaled state; ≈ 16 for RK4."""
    res = []
    for div in (1, 2, 4):
        r = simulate(p, t_end_s, h_s=h_s / div, save_every=div, **kw)
        res.append(r)
    n = min(len(r.t_s) for r in res)
    a, b, c = (r.y[n - 1] for r in res)
    if not (np.allclose(res[0].t_s[n - 1], res[1].t_s[n - 1]) and np.allclose(res[1].t_s[n - 1], res[2].t_s[n - 1])):
        raise ValueError("step sizes do not land on a common final time")
    scale = np.maximum(np.max(np.abs(res[2].y), axis=0), 1e-30)
    e1 = float(np.max(np.abs(a - b) / scale))
    e2 = float(np.max(np.abs(b - c) / scale))
    return e1 / e2, e1, e2


# ------------------------------------------------------------------------------------------------
# slow flow (multiple scales, absorber.md (c)); all nondimensional, slow time T1 = ε ω1 t
# ------------------------------------------------------------------------------------------------
def slowflow_pq(p: AbsorberParams, model: str = "paper", sigma: float = 0.0) -> tuple[float, float]:
    """Coupling coefficients (P, Q) of the solvability conditions, with ω̂2 = 1 + ε σ and μ̂ = μ/ε:
    P = (m r^2/Ig*) Mbar μ̂ ω̂2, Q = μ̂/(Mbar ω̂2) (paper) or μ̂/ω̂2 (eq2)."""
    _check_model(model)
    mu_hat = p.omega_g_rad_s / omega1_rad_s(p) / p.epsilon
    w2 = 1.0 + p.epsilon * sigma
    ratio = p.m_kg * p.r_m ** 2 / p.ig_star_kg_m2
    P = ratio * p.mbar * mu_hat * w2
    Q = mu_hat / (p.mbar * w2) if model == "paper" else mu_hat / w2
    return P, Q


def slowflow_matrix(p: AbsorberParams, sigma: float, xi1: float, xi2: float, model: str = "paper") -> np.ndarray:
    """Constant matrix of the linear slow flow for (A1, A2 e^{jσT1}):
    d/dT1 [u, w] = [[−ξ1, −P], [Q, −ξ2 ω̂2 + jσ]] [u, w]."""
    P, Q = slowflow_pq(p, model, sigma)
    w2 = 1.0 + p.epsilon * sigma
    return np.array([[-xi1, -P], [Q, -xi2 * w2 + 1j * sigma]], dtype=complex)


def slowflow_closed(p: AbsorberParams, T1, sigma: float = 0.0, xi1: float = 0.0, xi2: float = 0.0,
                    a10: float | None = None, model: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """Closed-form slow flow (matrix exponential by eigen-decomposition) from a1 = a10, a2 = 0.
    Returns (a1, a2) at slow times T1 (nondimensional amplitudes; a2 is in units of r)."""
    a10 = p.a10 if a10 is None else a10
    A = slowflow_matrix(p, sigma, xi1, xi2, model)
    lam, V = np.linalg.eig(A)
    c = np.linalg.solve(V, np.array([a10 / 2.0, 0.0], dtype=complex))
    T1 = np.atleast_1d(np.asarray(T1, dtype=float))
    z = (V[None, :, :] * (c[None, None, :] * np.exp(lam[None, None, :] * T1[:, None, None]))).sum(axis=2)
    return 2.0 * np.abs(z[:, 0]), 2.0 * np.abs(z[:, 1])


def slowflow_integrate(p: AbsorberParams, T1_end: float, sigma: float = 0.0, xi1: float = 0.0,
                       xi2: float = 0.0, a10: float | None = None, model: str = "paper",
                       n_out: int = 4001, form: str = "complex", rtol: float = 1e-10):
    """Numerical slow flow (scipy DOP853). ``form='complex'``: the linear complex equations for
    (A1, A2); ``form='polar'``: Eqs. (41), (42), (46) from a2(0) = 1e-9 a10, ψ(0) = π/2 (the polar
    form is singular at a2 = 0). Returns (T1, a1, a2)."""
    from scipy.integrate import solve_ivp

    a10 = p.a10 if a10 is None else a10
    P, Q = slowflow_pq(p, model, sigma)
    w2 = 1.0 + p.epsilon * sigma
    T = np.linspace(0.0, T1_end, n_out)
    if form == "complex":
        A = slowflow_matrix(p, sigma, xi1, xi2, model)

        def f(_t, z):
            u = z[0] + 1j * z[1]
            w = z[2] + 1j * z[3]
            du = A[0, 0] * u + A[0, 1] * w
            dw = A[1, 0] * u + A[1, 1] * w
            return [du.real, du.imag, dw.real, dw.imag]

        sol = solve_ivp(f, (0.0, T1_end), [a10 / 2, 0.0, 0.0, 0.0], method="DOP853", t_eval=T,
                        rtol=rtol, atol=1e-14 * a10)
        return T, 2 * np.hypot(sol.y[0], sol.y[1]), 2 * np.hypot(sol.y[2], sol.y[3])
    if form != "polar":
        raise ValueError(f"unknown form {form!r}")

    def g(_t, s):
        a1, a2, psi = s
        return [-xi1 * a1 - P * a2 * math.cos(psi),
                -xi2 * w2 * a2 + Q * a1 * math.cos(psi),
                sigma - (Q * a1 / a2) * math.sin(psi) + (P * a2 / a1) * math.sin(psi)]

    sol = solve_ivp(g, (0.0, T1_end), [a10, 1e-9 * a10, math.pi / 2], method="DOP853", t_eval=T,
                    rtol=rtol, atol=1e-16 * a10)
    return T, sol.y[0], sol.y[1]


def delta_a1_closed(p: AbsorberParams, sigma, model: str = "paper", a10: float | None = None) -> np.ndarray:
    """Undamped maximum drop of a1, Δa1 = a10 [1 − |σ|/sqrt(σ^2 + 4κ^2)] (κ^2 = P Q, independent of σ)."""
    a10 = p.a10 if a10 is None else a10
    s = np.asarray(sigma, dtype=float)
    P, Q = slowflow_pq(p, model, 0.0)
    return a10 * (1.0 - np.abs(s) / np.sqrt(s ** 2 + 4.0 * P * Q))


def delta_a1_numeric(p: AbsorberParams, sigma, model: str = "paper", T1_end: float = 2000.0,
                     n_out: int = 20001, a10: float | None = None) -> np.ndarray:
    """Δa1 = a10 − min a1 over 0 ≤ T1 ≤ T1_end, undamped, by the closed-form trajectory sampled on
    ``n_out`` points (the measurement of Table 3 / Fig. 7)."""
    a10 = p.a10 if a10 is None else a10
    T = np.linspace(0.0, T1_end, n_out)
    out = []
    for s in np.atleast_1d(np.asarray(sigma, dtype=float)):
        a1, _ = slowflow_closed(p, T, float(s), 0.0, 0.0, a10, model)
        out.append(a10 - a1.min())
    return np.array(out)


def bandwidth(p: AbsorberParams, model: str = "paper") -> dict:
    """Half-power band of Δa1(σ) (closed form), both criteria: Δa1 = max/2 gives σ = ±2κ/sqrt(3);
    Δa1 = max/√2 gives σ = ±2κ sqrt(q/(1−q)), q = (1 − 1/√2)^2. Nondimensional σ."""
    P, Q = slowflow_pq(p, model, 0.0)
    kappa = math.sqrt(P * Q)
    s_half = 2.0 * kappa / math.sqrt(3.0)
    q = (1.0 - 1.0 / math.sqrt(2.0)) ** 2
    s_rt2 = 2.0 * kappa * math.sqrt(q / (1.0 - q))
    return {"kappa": kappa,
            "half_max": {"sigma1": -s_half, "sigma2": s_half, "width": 2 * s_half},
            "max_over_sqrt2": {"sigma1": -s_rt2, "sigma2": s_rt2, "width": 2 * s_rt2}}


def bandwidth_from_samples(sigma, delta_a1) -> dict:
    """Half-power edges from sampled Δa1(σ) by linear interpolation either side of the peak (both
    criteria); None where the curve does not fall below the level inside the sampled range."""
    s = np.asarray(sigma, dtype=float)
    d = np.asarray(delta_a1, dtype=float)
    i0 = int(np.argmax(d))
    out = {}
    for name, lev in (("half_max", d[i0] / 2.0), ("max_over_sqrt2", d[i0] / math.sqrt(2.0))):
        lo = hi = None
        for i in range(i0, 0, -1):
            if d[i - 1] <= lev <= d[i]:
                lo = s[i - 1] + (lev - d[i - 1]) * (s[i] - s[i - 1]) / (d[i] - d[i - 1])
                break
        for i in range(i0, len(s) - 1):
            if d[i + 1] <= lev <= d[i]:
                hi = s[i] + (d[i] - lev) * (s[i + 1] - s[i]) / (d[i] - d[i + 1])
                break
        out[name] = {"sigma1": lo, "sigma2": hi,
                     "width": (hi - lo) if (lo is not None and hi is not None) else None}
    return out


def decay_rate(p: AbsorberParams, xi2, model: str = "paper", sigma: float = 0.0,
               reading: str = "printed") -> np.ndarray:
    """Slow-time decay rate −max Re λ of the damped slow flow (per unit T1) for absorber ratios ξ2.

    reading ``printed`` (assumption 8 i): ξ1 = xi1_slow and ξ2 plugged in as printed;
    ``scaled`` (ii): ξ̂ = ξ/ε for both ξ1 and ξ2 (physical damping ratios). Multiply by ε ω1 for 1/s.
    """
    if reading not in ("printed", "scaled"):
        raise ValueError(f"unknown reading {reading!r}")
    f = 1.0 if reading == "printed" else 1.0 / p.epsilon
    out = []
    for x2 in np.atleast_1d(np.asarray(xi2, dtype=float)):
        lam = np.linalg.eigvals(slowflow_matrix(p, sigma, p.xi1_slow * f, x2 * f, model))
        out.append(-float(np.max(lam.real)))
    return np.array(out)


def optimal_xi2(p: AbsorberParams, model: str = "paper", reading: str = "printed") -> dict:
    """ξ2 of fastest decay at σ = 0: closed form ξ2 = ξ1 + 2κ (in the slow-flow scaling; divided back
    by 1/ε for the ``scaled`` reading) and a numerical maximisation of ``decay_rate``."""
    from scipy.optimize import minimize_scalar

    P, Q = slowflow_pq(p, model, 0.0)
    kappa = math.sqrt(P * Q)
    f = 1.0 if reading == "printed" else 1.0 / p.epsilon
    closed = (p.xi1_slow * f + 2.0 * kappa) / f
    res = minimize_scalar(lambda z: -decay_rate(p, z, model, 0.0, reading)[0],
                          bounds=(0.0, 4.0 * closed), method="bounded", options={"xatol": 1e-10 * closed})
    return {"xi2_closed": closed, "xi2_numeric": float(res.x), "rate_max": float(-res.fun),
            "rate_units": "per unit slow time T1 (x eps*omega1 for 1/s)", "reading": reading}
