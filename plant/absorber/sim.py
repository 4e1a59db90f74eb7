"""Time domain of the absorber models: the kernel's state and parameter vector, the invariants,
the linearisation about the steady state, and :func:`simulate` (numba RK4) with its step size and
convergence check. SI. (The kernels' plain-Python twins are in :mod:`avc.reference`.)"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from plant import _absorber_kernels as _k
from plant.absorber.design import linear_frequencies, omega1_rad_s, static_offsets
from plant.absorber.params import AbsorberParams, _check_model
from plant.errors import PlantInputError


# ------------------------------------------------------------------------------------------------
# state, parameter vector, invariants
# ------------------------------------------------------------------------------------------------
# the slots of the kernels' parameter vector (IP, IG, ..., NPAR its length; layout in plant._absorber_kernels)
PARAM_SLOTS = SimpleNamespace(**{n: v for n, v in vars(_k).items()
                                 if n.isupper() and isinstance(v, int) and 0 <= v <= _k.NPAR})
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
# linearisation about the steady state (Jacobian of the kernels' right-hand side)
# ------------------------------------------------------------------------------------------------
def linearised_eigenvalues(p: AbsorberParams, model: str = "eq2", locked: bool = False,
                           rel_step: float = 1e-4) -> np.ndarray:
    """Eigenvalues (1/s) of the Jacobian of the kernels' RHS about the steady state (km = k0,
    cm and c as in ``p``), by central differences. Includes the rigid-mode zeros for eq2."""
    _check_model(model)
    q = p.with_(k1_n_per_m=0.0, e1_m=0.0)
    y0 = initial_state(q, "static", model=model, locked=locked)
    pv = param_vector(q, model=model, locked=locked)
    rhs = _k.rhs_eq2 if model == "eq2" else _k.rhs_paper

    def f(t, y, pv):
        dy = np.zeros_like(y)
        rhs(t, y, pv, dy)
        return dy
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
