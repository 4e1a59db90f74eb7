"""Time domain of the absorber models: the kernel's state and parameter vector, the invariants,
the plain-Python twins of the numba kernels (``plant._absorber_kernels``), the linearisation about
the steady state, and :func:`simulate` (numba RK4) with its step size and convergence check. SI."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from plant import _absorber_kernels as _k
from plant.absorber.design import linear_frequencies, omega1_rad_s, static_offsets
from plant.absorber.params import AbsorberParams, _check_model
from plant.errors import PlantInputError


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
        raise PlantInputError(f"unknown drive {drive!r}; expected torque or prescribed")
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
        raise PlantInputError(f"unknown initial state {kind!r}; expected static or unloaded")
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
# linearisation about the steady state (Jacobian of the plain-Python RHS)
# ------------------------------------------------------------------------------------------------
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
            raise PlantInputError(f"no samples in the window ({t_end_s - window_s}, {t_end_s}] s")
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
        raise PlantInputError(f"t_end_s must be > 0, got {t_end_s!r}", parameter="t_end_s")
    h = step_size(p, model=model)[0] if h_s is None else float(h_s)
    if not (math.isfinite(h) and h > 0):
        raise PlantInputError(f"h_s must be > 0, got {h_s!r}", parameter="h_s")
    if save_every < 1:
        raise PlantInputError("save_every must be >= 1", parameter="save_every")
    pv = param_vector(p, model=model, locked=locked, drive=drive, w_ref_rad_s=w_ref_rad_s,
                      t_ramp_s=t_ramp_s, tp_n_m=tp_n_m, pulse_n_m=pulse_n_m, pulse_end_s=pulse_end_s)
    if y0 is None:
        y0 = initial_state(p, "static", model=model, locked=locked)
    y = np.asarray(y0, dtype=float).copy()
    nstate = 6 if model == "eq2" else 4
    if y.shape != (nstate,) or not np.all(np.isfinite(y)):
        raise PlantInputError(f"y0 must be {nstate} finite numbers, got shape {y.shape}", parameter="y0")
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
        raise PlantInputError("step sizes do not land on a common final time")
    scale = np.maximum(np.max(np.abs(res[2].y), axis=0), 1e-30)
    e1 = float(np.max(np.abs(a - b) / scale))
    e2 = float(np.max(np.abs(b - c) / scale))
    return e1 / e2, e1, e2
