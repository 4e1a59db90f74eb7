"""Numba kernels of the 3-DOF gear pair with the internal-resonance absorber (Jin et al. 2022).

Private module: the kernels take only arrays and scalars. ``plant.absorber`` validates the input,
builds the parameter vector ``p`` (layout below, SI units) and wraps the output.

Integrator: classical fixed-step RK4. ``plant.absorber.step_size`` chooses the step from the highest
frequency of the problem (128 steps per period of max(ω1 + ωm, ω_split_high + ωm, ω2)).

State of the Eq. (2) model, perturbation about the reference rotation θp_ref = w_ref t,
θg_ref = (Rp/Rg) w_ref t (keeps the large rotation angles out of the mesh deflection):

    y = [φp, φg, x, φp', φg', x']      θp = w_ref t + φp,  θg = (Rp/Rg) w_ref t + φg    (rad, m, rad/s, m/s)

State of the paper's reduced Eqs. (12)-(13):   y = [y2, x, y2', x']   (rad, m, rad/s, m/s)

Mesh force along the line of action (sign convention of this code):

    F = km(t) (delta − e(t)) + cm (delta' − e'(t)),   delta = Rp θp − Rg θg,
    km = k0 + k1 cos(ωm t + φk),  e = e0 + e1 sin(ωm t + φe)                            (N)

so a positive transmission error e *reduces* the mesh compression (delta = e is force-free).
"""
from __future__ import annotations

import numpy as np
from jit_cache import njit

# ---- layout of the parameter vector p (all SI) --------------------------------------------------
IP = 0        # pinion inertia, kg m^2
IG = 1        # gear inertia (without absorber), kg m^2
MA = 2        # absorber mass, kg
RA = 3        # absorber equilibrium radius, m
RP = 4        # pinion base radius, m
RG = 5        # gear base radius, m
K0 = 6        # mean mesh stiffness, N/m
K1 = 7        # mesh stiffness fluctuation amplitude, N/m
WM = 8        # mesh frequency, rad/s
PHIK = 9      # stiffness phase, rad
CM = 10       # mesh damping, N s/m
KA = 11       # absorber stiffness, N/m
CA = 12       # absorber damping, N s/m
TP = 13       # constant pinion driving torque, N m
TG = 14       # load torque on the gear, N m
E0 = 15       # static transmission error, m
E1 = 16       # transmission-error amplitude, m
PHIE = 17     # transmission-error phase, rad
WREF = 18     # reference pinion speed of the perturbation coordinates, rad/s
LOCK = 19     # 1.0: absorber locked at x = 0 ("without absorber")
DRIVE = 20    # 0.0: free pinion driven by torque; 1.0: prescribed pinion angle (ramp then constant)
TRAMP = 21    # prescribed drive: ramp time 0 -> w_drive, s
WDRIVE = 22   # prescribed drive: final pinion speed, rad/s
TPULSE = 23   # extra pinion torque for t < TPULSE_END (torque-driven start), N m
TPULSE_END = 24
# paper model only (derived constants)
ME = 25       # equivalent LOA mass Ip Ig*/D, kg
MBAR = 26     # Mbar = Ip Rg^2 / D
OMG = 27      # nominal gear speed Ω of the paper model, rad/s
NPAR = 28
RESYNC = 1024  # RK4: exact phasor every RESYNC steps


@njit(cache=True)
def _prescribed(t, p):
    """Prescribed pinion motion: returns (φp, φp', θp'') for the ramp 0 -> w_drive in t_ramp."""
    w = p[WDRIVE]
    tr = p[TRAMP]
    if tr > 0.0 and t < tr:
        th = 0.5 * w * t * t / tr
        thd = w * t / tr
        thdd = w / tr
    else:
        th = w * (t - 0.5 * tr)
        thd = w
        thdd = 0.0
    return th - p[WREF] * t, thd - p[WREF], thdd


@njit(cache=True)
def _forcing(t, p):
    """Mesh stiffness km(t) [N/m], transmission error e(t) [m] and its rate e'(t) [m/s]."""
    arg_m = p[WM] * t
    km = p[K0] + p[K1] * np.cos(arg_m + p[PHIK])
    e = p[E0] + p[E1] * np.sin(arg_m + p[PHIE])
    ed = p[E1] * p[WM] * np.cos(arg_m + p[PHIE])
    return km, e, ed


@njit(cache=True)
def rhs_eq2(t, y, p, dy):
    """Right-hand side of Eq. (2) (free or prescribed pinion, absorber free or locked), in place."""
    km, e, ed = _forcing(t, p)
    _rhs_eq2(t, y, p, km, e, ed, dy)


@njit(cache=True)
def _rhs_eq2(t, y, p, km, e, ed, dy):
    """Eq. (2) with the time-varying mesh terms given (the RK4 gets them from rotating phasors)."""
    php = y[0]
    phg = y[1]
    x = y[2]
    phpd = y[3]
    phgd = y[4]
    xd = y[5]
    thpdd = 0.0
    if p[DRIVE] == 1.0:
        php, phpd, thpdd = _prescribed(t, p)
    if p[LOCK] == 1.0:
        x = 0.0
        xd = 0.0
    delta = p[RP] * php - p[RG] * phg
    deltad = p[RP] * phpd - p[RG] * phgd
    f = km * (delta - e) + p[CM] * (deltad - ed)
    thgd = p[RP] / p[RG] * p[WREF] + phgd
    rx = p[RA] + x
    jg = p[IG] + p[MA] * rx * rx
    thgdd = (-p[TG] + p[RG] * f - 2.0 * p[MA] * rx * xd * thgd) / jg
    if p[DRIVE] != 1.0:
        tp = p[TP]
        if t < p[TPULSE_END]:
            tp += p[TPULSE]
        thpdd = (tp - p[RP] * f) / p[IP]
    dy[0] = phpd
    dy[1] = phgd
    dy[3] = thpdd
    dy[4] = thgdd
    if p[LOCK] == 1.0:
        dy[2] = 0.0
        dy[5] = 0.0
    else:
        dy[2] = xd
        dy[5] = (-p[CA] * xd - p[KA] * x) / p[MA] + rx * thgd * thgd


@njit(cache=True)
def rhs_paper(t, y, p, dy):
    """Right-hand side of the paper's reduced Eqs. (12)-(13) with signs restored, in place."""
    km, e, ed = _forcing(t, p)
    _rhs_paper(t, y, p, km, e, ed, dy)


@njit(cache=True)
def _rhs_paper(t, y, p, km, e, ed, dy):
    y2 = y[0]
    x = y[1]
    y2d = y[2]
    xd = y[3]
    if p[LOCK] == 1.0:
        x = 0.0
        xd = 0.0
    mbar = p[MBAR]
    igs = p[IG] + p[MA] * p[RA] * p[RA]
    y2e = -(mbar / p[RG]) * e
    y2ed = -(mbar / p[RG]) * ed
    omg = p[OMG]
    m = p[MA]
    r = p[RA]
    rhs = (-(p[CM] / p[ME]) * (y2d - y2ed) - (km / p[ME]) * (y2 - y2e)
           - (p[TG] + 2.0 * m * xd * (x + r) * (mbar * omg + y2d)) / igs)
    y2dd = rhs / (1.0 + (2.0 * m * r * x + m * x * x) / igs)
    dy[0] = y2d
    dy[2] = y2dd
    if p[LOCK] == 1.0:
        dy[1] = 0.0
        dy[3] = 0.0
    else:
        w = omg + y2d / mbar
        dy[1] = xd
        dy[3] = (-p[CA] * xd - p[KA] * x) / m + w * w * (x + r)


@njit(cache=True)
def _delta(t, y, p, model):
    if model == 0:
        php = y[0]
        if p[DRIVE] == 1.0:
            php = _prescribed(t, p)[0]
        return p[RP] * php - p[RG] * y[1]
    return -(p[RG] / p[MBAR]) * y[0]


@njit(cache=True)
def rk4(y0, t0, h, n_steps, save_every, p, model):
    """Fixed-step RK4 of model 0 (Eq. 2) or 1 (Eqs. 12-13).

    Returns (t_save, y_save, dmin, dmax): the state every ``save_every`` steps (first row = y0),
    and the min/max of the LOA deflection delta (m) over each block of ``save_every`` steps
    (block b covers (t_save[b], t_save[b+1]]).
    """
    n = y0.shape[0]
    n_out = n_steps // save_every
    ts = np.empty(n_out + 1)
    ys = np.empty((n_out + 1, n))
    dmin = np.empty(n_out)
    dmax = np.empty(n_out)
    y = y0.copy()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    ts[0] = t0
    ys[0, :] = y
    t = t0
    lo = 1e300
    hi = -1e300
    ib = 0
    # km(t), e(t), e'(t) from two unit phasors at the mesh frequency, rotated by w_m h/2 per half
    # step instead of 12 cos/sin calls per step; re-synchronised from the exact time every RESYNC
    # steps, so the round-off of the recurrence stays ~1e-15 (the kernel equals the plain-Python
    # reference, which calls cos/sin, to < 1e-12)
    wm = p[WM]
    rc = np.cos(0.5 * wm * h)
    rs = np.sin(0.5 * wm * h)
    k0 = p[K0]
    k1a = p[K1]
    e0 = p[E0]
    e1a = p[E1]
    kc = 1.0
    ks = 0.0
    ec = 1.0
    es = 0.0
    for i in range(n_out * save_every):
        if i % RESYNC == 0:
            kc = np.cos(wm * t + p[PHIK])
            ks = np.sin(wm * t + p[PHIK])
            ec = np.cos(wm * t + p[PHIE])
            es = np.sin(wm * t + p[PHIE])
        km1 = k0 + k1a * kc
        e1v = e0 + e1a * es
        ed1 = e1a * wm * ec
        kc, ks = kc * rc - ks * rs, ks * rc + kc * rs
        ec, es = ec * rc - es * rs, es * rc + ec * rs
        kmh = k0 + k1a * kc
        eh = e0 + e1a * es
        edh = e1a * wm * ec
        kc, ks = kc * rc - ks * rs, ks * rc + kc * rs
        ec, es = ec * rc - es * rs, es * rc + ec * rs
        km4 = k0 + k1a * kc
        e4 = e0 + e1a * es
        ed4 = e1a * wm * ec
        if model == 0:
            _rhs_eq2(t, y, p, km1, e1v, ed1, k1)
        else:
            _rhs_paper(t, y, p, km1, e1v, ed1, k1)
        for j in range(n):
            tmp[j] = y[j] + 0.5 * h * k1[j]
        if model == 0:
            _rhs_eq2(t + 0.5 * h, tmp, p, kmh, eh, edh, k2)
        else:
            _rhs_paper(t + 0.5 * h, tmp, p, kmh, eh, edh, k2)
        for j in range(n):
            tmp[j] = y[j] + 0.5 * h * k2[j]
        if model == 0:
            _rhs_eq2(t + 0.5 * h, tmp, p, kmh, eh, edh, k3)
        else:
            _rhs_paper(t + 0.5 * h, tmp, p, kmh, eh, edh, k3)
        for j in range(n):
            tmp[j] = y[j] + h * k3[j]
        if model == 0:
            _rhs_eq2(t + h, tmp, p, km4, e4, ed4, k4)
        else:
            _rhs_paper(t + h, tmp, p, km4, e4, ed4, k4)
        for j in range(n):
            y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        t = t0 + (i + 1) * h
        if model == 0:
            if p[DRIVE] == 1.0:
                a, b, _c = _prescribed(t, p)
                y[0] = a
                y[3] = b
            if p[LOCK] == 1.0:
                y[2] = 0.0
                y[5] = 0.0
        elif p[LOCK] == 1.0:
            y[1] = 0.0
            y[3] = 0.0
        d = _delta(t, y, p, model)
        if d < lo:
            lo = d
        if d > hi:
            hi = d
        if (i + 1) % save_every == 0:
            ib += 1
            ts[ib] = t
            ys[ib, :] = y
            dmin[ib - 1] = lo
            dmax[ib - 1] = hi
            lo = 1e300
            hi = -1e300
    return ts, ys, dmin, dmax
