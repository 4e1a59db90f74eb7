"""Exact step-size bound of the real two-weight narrowband FxLMS loop on a discrete modal plant,
from the unit-circle crossing condition (no dense eigenvalues). Plain arrays in, a float out;
this module imports neither ``plant`` nor ``avc``.

The loop (the exact LTI model of ``avc.engine.paths.notch_loop_matrix``): plant modes i with ZOH
blocks A_i = [[a11, a12], [a21, a22]], input (g1, g2) b_act, error row (hq, hqd) and feedthrough d_f,
so the error per actuator force is H(z) = d_f + sum_i (beta1_i z + beta0_i)/(z^2 - t_i z + d_i);
the secondary path is S(z) = z^{-D} H(z). With a tonal reference the two weights per harmonic are the
LTI notch G(z) = U/E = -mu sum_h N_h(z)/D_h(z), N_h = Re(conj(Shat_h) p_h) z - Re(Shat_h),
D_h = z^2 - 2 cos(w_h) z + 1, p_h = e^{j w_h}. The closed loop 1 - S G = 0 is

    a(z) + mu b(z) = 0,  a = det(zI - A) z^D prod_h D_h,  b = det(zI - A) H(z) sum_h N_h prod_{k!=h} D_k,

deg b < deg a, so no root comes from infinity. At mu = 0 the roots are the plant poles (inside the
circle: damped modes; modes the loop cannot see or drive are left out), D roots at 0 and the notch
poles e^{+-j w_h} ON the circle. So the loop is stable for small mu > 0 iff every notch branch moves
inward, and it stays stable up to the first mu > 0 at which a root reaches |z| = 1.

On z = e^{j theta}, D_h = z R_h(theta) with the REAL R_h = 2 (cos theta - cos w_h), so

    mu(theta) = -1/(S sum_h N_h/D_h) = R(theta)/k(theta),  R = prod_h R_h,
    k(theta) = -z^{-1} S(z) sum_h N_h(z) prod_{k!=h} R_k(theta),

and k is smooth on the circle (no notch poles). A root is on the circle at a real mu exactly where
Im k(theta) = 0, with mu = R/Re k; theta = 0 and pi (real roots at z = +-1) always have Im k = 0.

* Notch branches: near z_h = e^{j w_h}, to first order in mu,
  conj(z_h)(z - z_h) = mu k(w_h)/(2j sin(w_h) prod_{k!=h} R_k(w_h)): the branch moves inward iff
  Im k(w_h)/prod_{k!=h} R_k(w_h) < 0 (one harmonic, exact model: iff Re(S conj(Shat)) > 0, the 90 deg
  rule). Otherwise no mu > 0 is stable: mu_max = 0.
* Crossings: Im k on a grid in (0, pi) that is fine where k varies fast (spacing c (sigma_i + |theta -
  theta_i|) about each plant pole of radius 1 - sigma_i at angle theta_i, at most c/(D + H + 2)
  elsewhere), every sign change refined by a vectorised Illinois (regula falsi) iteration, and every
  local dip of |Im k| that a parabola through three points says might hide two close zeros resampled
  64x. mu_max = the smallest positive mu = R/Re k over the crossings and theta = 0, pi. inf ("no
  crossing") is only a guard: with S != 0 somewhere, deg b < deg a sends roots to infinity as mu
  grows, so they cross the circle at some finite mu; with S = 0 at the notches the branches do not
  move and mu_max = 0.

Cost: O(n_grid n_modes) with n_grid ~ 2 sum_i log(cell_i/sigma_i)/log(1 + c) + (D + H + 2) pi/c over
the plant poles not shadowed by a closer one (about 500 points on the 75-mode rotor).

Several actuators (J) and sensors (K), :func:`multichannel_bound`: G_jk = -mu sum_h N_kjh/D_h (N_kjh from
Shat_kjh as above), the loop det(I - S G) = 0 with S = z^{-D} H (K x J). With Q = sum_h N_h prod_{k!=h} R_k
(J x K), a root is at e^{j theta} for a real mu exactly where the M x M matrix (M = min(J, K))
K(theta) = -z^{-D-1} H Q (K <= J; -z^{-D-1} Q H else) has a real eigenvalue kappa: mu = R/kappa (M = 1:
the k above). The notch roots start inward iff eig(S Shat^H) at each line have Re > 0 (the classical
condition). Crossings of the real axis by eigenvalues are counted and refined as :func:`_multi_roots`
says, so branches that swap order do not matter.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from controllers.errors import ControllerInputError

GRID_FACTOR = 0.15      # c: grid spacing per unit of distance to the nearest plant pole


StabilityInputError = ControllerInputError     # the name this module's callers and tests know


@dataclass(frozen=True)
class NarrowbandBound:
    """The result of :func:`narrowband_bound`.

    ``mu_max`` [the loop's mu units]: 0 (no mu > 0 stable), a finite crossing, or inf.
    ``theta_rad``: the angle of the crossing root (nan if none); ``reason``: "crossing",
    "plant unstable", "notch branch outward at harmonic h" or "no crossing".
    ``branch_rates``: per harmonic -Re(conj(z_h) dz_h/dmu), the notch root's inward speed per unit mu
    (> 0: inward)."""

    mu_max: float
    theta_rad: float
    reason: str
    branch_rates: tuple
    n_grid: int


def modal_coefficients(a11, a12, a21, a22, g1, g2, b_act, hq, hqd):
    """Per mode the second-order section of H(z) = d_f + sum (beta1 z + beta0)/(z^2 - t z + d),
    for the modes the loop sees and drives ((hq, hqd) != 0 and b_act != 0).
    Returns (beta1, beta0, t, d), each 1-D over the kept modes."""
    a11, a12, a21, a22, g1, g2, b, hq, hqd = [np.asarray(x, dtype=float).ravel()
                                              for x in (a11, a12, a21, a22, g1, g2, b_act, hq, hqd)]
    n = a11.shape[0]
    if any(x.shape[0] != n for x in (a12, a21, a22, g1, g2, b, hq, hqd)):
        raise ControllerInputError("a11, a12, a21, a22, g1, g2, b_act, hq, hqd: must all have one entry per mode",
                                   parameter="a11")
    keep = ((hq != 0) | (hqd != 0)) & (b != 0)
    a11, a12, a21, a22, g1, g2, b, hq, hqd = [x[keep] for x in (a11, a12, a21, a22, g1, g2, b, hq, hqd)]
    beta1 = b * (hq * g1 + hqd * g2)
    beta0 = b * (hq * (a12 * g2 - a22 * g1) + hqd * (a21 * g1 - a11 * g2))
    return beta1, beta0, a11 + a22, a11 * a22 - a12 * a21


def plant_poles(t, d) -> np.ndarray:
    """The poles of the sections z^2 - t z + d in the closed upper half plane (one per complex pair,
    both of a real pair)."""
    disc = t * t - 4.0 * d
    sq = np.sqrt(disc.astype(complex))
    r1 = 0.5 * (t + sq)
    r2 = 0.5 * (t - sq)
    real = disc >= 0
    return np.concatenate([r1.real + 1j * np.abs(r1.imag), r2[real].real + 0j])


def secondary_path_h(theta, beta1, beta0, t, d, d_f) -> np.ndarray:
    """H(e^{j theta}) = d_f + sum_i (beta1 z + beta0)/(z^2 - t z + d) at the angles ``theta`` [rad/sample]
    (real arithmetic on cos/sin; (n_theta,) complex)."""
    th = np.asarray(theta, dtype=float)
    c = np.cos(th)[:, None]
    s = np.sin(th)[:, None]
    c2 = np.cos(2.0 * th)[:, None]
    s2 = np.sin(2.0 * th)[:, None]
    dr = c2 - t * c + d
    di = s2 - t * s
    nr = beta1 * c + beta0
    ni = beta1 * s
    inv = 1.0 / (dr * dr + di * di)
    hr = ((nr * dr + ni * di) * inv).sum(axis=1)
    hi = ((ni * dr - nr * di) * inv).sum(axis=1)
    return hr + d_f + 1j * hi


def _controller_terms(theta, n1, n0, cw):
    """(Q(theta), R(theta)): Q = sum_h N_h(z) prod_{k!=h} R_k, R = prod_h R_h, R_h = 2 (cos theta - cw_h)."""
    th = np.asarray(theta, dtype=float)
    z = np.exp(1j * th)
    Rh = 2.0 * (np.cos(th)[:, None] - cw[None, :])           # (n, H)
    Nh = n1[None, :] * z[:, None] + n0[None, :]
    H = cw.shape[0]
    Q = np.zeros(th.shape[0], dtype=complex)
    for h in range(H):
        term = Nh[:, h]
        for k in range(H):
            if k != h:
                term = term * Rh[:, k]
        Q = Q + term
    return Q, np.prod(Rh, axis=1)


class _Loop:
    """k(theta) and R(theta) of the loop (see the module docstring)."""

    def __init__(self, beta1, beta0, t, d, d_f, delay, n1, n0, cw):
        self.args = (beta1, beta0, t, d, float(d_f))
        self.D = int(delay)
        self.n1, self.n0, self.cw = n1, n0, cw

    def k_r(self, theta):
        th = np.asarray(theta, dtype=float)
        h = secondary_path_h(th, *self.args)
        Q, R = _controller_terms(th, self.n1, self.n0, self.cw)
        return -np.exp(-1j * (self.D + 1) * th) * h * Q, R

    def im_k(self, theta):
        return self.k_r(theta)[0].imag


def _envelope_cells(th_p, sig):
    """Poles not dominated in rho(theta) = min_i (sigma_i + |theta - theta_i|), sorted by angle, and
    the boundaries of their cells [left, right]."""
    dom = sig[:, None] >= sig[None, :] + np.abs(th_p[:, None] - th_p[None, :])
    np.fill_diagonal(dom, False)
    # of exact ties keep the first: a pole is dropped if dominated by one not dropped for a tie
    tie = dom & dom.T
    dom &= ~(tie & (np.arange(len(sig))[:, None] < np.arange(len(sig))[None, :]))
    keep = ~dom.any(axis=1)
    th_k, sg_k = th_p[keep], sig[keep]
    o = np.argsort(th_k, kind="stable")
    th_k, sg_k = th_k[o], sg_k[o]
    b = 0.5 * (th_k[:-1] + th_k[1:] + sg_k[1:] - sg_k[:-1])
    b = np.clip(b, th_k[:-1], th_k[1:])
    left = np.concatenate([[0.0], b])
    right = np.concatenate([b, [math.pi]])
    return th_k, sg_k, left, right


def _geometric_side(th0, sg, ext, c, sign):
    """th0 + sign sg ((1 + c)^k - 1), k = 1.., up to and including the first point past ext (per pole)."""
    kmax = np.ceil(np.log1p(np.maximum(ext, 0.0) / sg) / math.log1p(c)).astype(int)
    kmax = np.where(ext > 0, kmax, 0)
    if kmax.sum() == 0:
        return np.zeros(0)
    idx = np.repeat(np.arange(len(th0)), kmax)
    start = np.cumsum(kmax) - kmax
    k = np.arange(kmax.sum()) - np.repeat(start, kmax) + 1
    return th0[idx] + sign * sg[idx] * np.expm1(k * math.log1p(c))


def crossing_grid(poles, delay: int, n_harm: int, c: float = GRID_FACTOR) -> np.ndarray:
    """Sorted angles in [0, pi]: spacing <= c (sigma + |theta - theta_i|) near each pole (radius
    1 - sigma at angle theta_i), <= c/(D + H + 2) everywhere."""
    th_p = np.abs(np.angle(poles))
    sig = 1.0 - np.abs(poles)
    parts = []
    if len(poles):
        th_k, sg_k, left, right = _envelope_cells(th_p, sig)
        parts += [th_k, _geometric_side(th_k, sg_k, right - th_k, c, 1.0),
                  _geometric_side(th_k, sg_k, th_k - left, c, -1.0)]
    n_bg = int(math.ceil(math.pi * (delay + n_harm + 2) / c)) + 1
    parts.append(np.linspace(0.0, math.pi, n_bg))
    g = np.concatenate(parts)
    g = g[(g >= 0.0) & (g <= math.pi)]
    return np.unique(g)


def _illinois(fun, a, b, fa, fb, xtol=1e-15, maxit=100):
    """Vectorised Illinois regula falsi on brackets [a, b] with fa fb < 0; returns the roots."""
    a, b, fa, fb = a.copy(), b.copy(), fa.copy(), fb.copy()
    side = np.zeros(a.shape, dtype=int)
    active = np.ones(a.shape, dtype=bool)
    x = 0.5 * (a + b)
    for _ in range(maxit):
        if not active.any():
            break
        ia = np.nonzero(active)[0]
        xa = (a[ia] * fb[ia] - b[ia] * fa[ia]) / (fb[ia] - fa[ia])
        bad = ~((xa > np.minimum(a[ia], b[ia])) & (xa < np.maximum(a[ia], b[ia])))
        xa[bad] = 0.5 * (a[ia][bad] + b[ia][bad])
        fx = fun(xa)
        x[ia] = xa
        left = np.sign(fx) == np.sign(fa[ia])       # root between xa and b: replace a
        # a <- x (root in [x, b]); halve fb if a was replaced last time too (Illinois)
        ja, jb = ia[left], ia[~left]
        a[ja], fa[ja] = xa[left], fx[left]
        fb[ja] = np.where(side[ja] == -1, 0.5 * fb[ja], fb[ja])
        side[ja] = -1
        b[jb], fb[jb] = xa[~left], fx[~left]
        fa[jb] = np.where(side[jb] == 1, 0.5 * fa[jb], fa[jb])
        side[jb] = 1
        done = (np.abs(b[ia] - a[ia]) <= xtol * (1.0 + np.abs(xa))) | (fx == 0.0)
        active[ia[done]] = False
    return x


def _dips(th, f):
    """Indices i (interior) where f[i-1], f[i], f[i+1] share a sign, |f[i]| is a local minimum and the
    parabola through the three points crosses zero (two close zeros may hide in [th[i-1], th[i+1]])."""
    f0, f1, f2 = f[:-2], f[1:-1], f[2:]
    x0, x1, x2 = th[:-2], th[1:-1], th[2:]
    cand = (np.sign(f0) == np.sign(f1)) & (np.sign(f1) == np.sign(f2)) & (np.abs(f1) < np.abs(f0)) \
        & (np.abs(f1) < np.abs(f2))
    i = np.nonzero(cand)[0]
    if len(i) == 0:
        return i
    # divided differences: p(x) = f1 + s (x - x1) + q (x - x1)^2 ... via Newton form
    d01 = (f1[i] - f0[i]) / (x1[i] - x0[i])
    d12 = (f2[i] - f1[i]) / (x2[i] - x1[i])
    q = (d12 - d01) / (x2[i] - x0[i])
    s = d01 + q * (x1[i] - x0[i])          # p'(x1)
    with np.errstate(divide="ignore", invalid="ignore"):
        pmin = f1[i] - s * s / (4.0 * q)
    hide = (q != 0) & (np.sign(pmin) != np.sign(f1[i]))
    return i[hide] + 1


def narrowband_bound(a11, a12, a21, a22, g1, g2, b_act, hq, hqd, d_f, delay, omegas_rad, shat_gains,
                     grid_factor: float = GRID_FACTOR) -> NarrowbandBound:
    """mu_max of the real two-weight narrowband FxLMS loop on the discrete modal plant, exact.

    Arrays per mode (ZOH, the layout of ``avc.engine.records.LoopPlantArrays``): a11, a12, a21, a22, g1, g2,
    b_act (actuator modal gain), hq, hqd (error row); d_f the error's direct feedthrough of the
    actuator force; ``delay`` D >= 0 samples of computational delay (S = z^{-D} H); ``omegas_rad`` the
    harmonic frequencies [rad/sample] (distinct modulo 2 pi and its mirror, not 0 or pi) and
    ``shat_gains`` the model gains Shat_h (complex). Stable iff 0 < mu < mu_max (see the module
    docstring); the grid factor c trades time for safety against close pairs of crossings."""
    beta1, beta0, t, d = modal_coefficients(a11, a12, a21, a22, g1, g2, b_act, hq, hqd)
    if int(delay) != delay or delay < 0:
        raise ControllerInputError(f"delay: must be an integer >= 0 samples, got {delay}", parameter="delay")
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    sh = np.atleast_1d(np.asarray(shat_gains, dtype=complex))
    if om.ndim != 1 or len(om) == 0 or sh.shape != om.shape:
        raise ControllerInputError("omegas_rad, shat_gains: must be 1-D of equal length >= 1", parameter="omegas_rad")
    if not np.all(np.isfinite(om)) or not np.all(np.isfinite(sh)):
        raise ControllerInputError("omegas_rad, shat_gains: must be finite", parameter="omegas_rad")
    if not (math.isfinite(float(d_f))):
        raise ControllerInputError(f"d_f: must be finite, got {d_f}", parameter="d_f")
    cw, th_h = _notch_angles(om, grid_factor)
    D = int(delay)
    p = np.exp(1j * om)
    n1 = np.real(np.conj(sh) * p)
    n0 = -np.real(sh)
    loop = _Loop(beta1, beta0, t, d, d_f, D, n1, n0, cw)
    poles = plant_poles(t, d)
    nh = len(om)
    # notch branches at mu -> 0+
    k_h, _ = loop.k_r(th_h)
    rates, refused = _notch_start(k_h[:, None], cw, th_h, poles)
    if refused is not None:
        return refused

    # crossings
    xr, n_grid = _circle_roots(loop.im_k, crossing_grid(poles, D, nh, grid_factor))
    kx, Rx = loop.k_r(xr)
    ke, Re = loop.k_r(np.array([0.0, math.pi]))            # theta = 0, pi: Im k = 0 always
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = np.concatenate([Rx / kx.real, Re / ke.real])
    return _first(mu, np.concatenate([xr, [0.0, math.pi]]), rates, n_grid)


def _notch_start(kap, cw, th_h, poles):
    """(rates, refused): per harmonic the slowest inward speed of the notch roots per unit mu from the
    eigenvalues kap (H, M) of k (K) at the notch angles; refused: the bound 0 if the plant is unstable
    or a branch moves outward, else None."""
    nh = len(cw)
    rates = []
    for h in range(nh):
        others = float(np.prod([2.0 * (cw[h] - cw[k]) for k in range(nh) if k != h]))
        rates.append(float(np.min(-kap[h].imag / (2.0 * math.sin(th_h[h]) * others))))
    if len(poles) and np.max(np.abs(poles)) >= 1.0:
        return rates, NarrowbandBound(0.0, math.nan, "plant unstable", tuple(rates), 0)
    for h in range(nh):
        if not rates[h] > 0.0:
            return rates, NarrowbandBound(0.0, float(th_h[h]), f"notch branch outward at harmonic {h}",
                                          tuple(rates), 0)
    return rates, None


def _notch_angles(om, grid_factor):
    """(cos w_h, the notch angles folded into [0, pi]), after checking them and the grid factor."""
    if not (0.0 < grid_factor <= 0.5):
        raise ControllerInputError(f"grid_factor: must be in (0, 0.5], got {grid_factor}", parameter="grid_factor")
    cw = np.cos(om)
    th_h = np.arccos(np.clip(cw, -1.0, 1.0))
    if np.any(np.sin(th_h) < 1e-9):
        raise ControllerInputError("omegas_rad: must not be 0 or pi (mod 2 pi): the notch would be a double pole",
                                   parameter="omegas_rad")
    if len(om) > 1 and np.min(np.diff(np.sort(th_h))) < 1e-9:
        raise ControllerInputError("omegas_rad: must be distinct after folding into [0, pi] (mod 2 pi, w ~ -w)",
                                   parameter="omegas_rad")
    return cw, th_h


def _circle_roots(fun, grid):
    """The zeros in (0, pi) of the real indicator ``fun`` (zero at 0 and pi by symmetry): its sign changes
    on ``grid`` (plus 64x resampled dips, :func:`_dips`) refined by :func:`_illinois`. Returns (roots,
    the number of grid points)."""
    def values(g):
        f = fun(g)
        f[0] = 0.0 if g[0] == 0.0 else f[0]                 # the indicator is 0 at 0 and pi exactly
        f[-1] = 0.0 if g[-1] == math.pi else f[-1]
        return f
    f = values(grid)
    extra = [np.linspace(grid[i - 1], grid[i + 1], 66)[1:-1] for i in _dips(grid, f)]
    if extra:
        grid = np.unique(np.concatenate([grid] + extra))
        f = values(grid)
    sc = np.nonzero(f[:-1] * f[1:] < 0.0)[0]
    if len(sc) == 0:
        return np.zeros(0), len(grid)
    return _illinois(fun, grid[sc], grid[sc + 1], f[sc], f[sc + 1]), len(grid)


def _first(mu, th, rates, n_grid):
    """The bound from the candidate crossings (mu, theta): the smallest finite mu > 0, else inf."""
    ok = np.isfinite(mu) & (mu > 0.0)
    if not ok.any():
        return NarrowbandBound(math.inf, math.nan, "no crossing", tuple(rates), n_grid)
    j = np.argmin(np.where(ok, mu, np.inf))
    return NarrowbandBound(float(mu[j]), float(th[j]), "crossing", tuple(rates), n_grid)


def narrowband_mu_max(a11, a12, a21, a22, g1, g2, b_act, hq, hqd, d_f, delay, omegas_rad, shat_gains,
                      grid_factor: float = GRID_FACTOR) -> float:
    """mu_max of :func:`narrowband_bound` (0: no mu > 0 stable; inf: every mu > 0 stable)."""
    return narrowband_bound(a11, a12, a21, a22, g1, g2, b_act, hq, hqd, d_f, delay, omegas_rad, shat_gains,
                            grid_factor).mu_max


# ---------------------------------------------------------------- several actuators and sensors

def multichannel_sections(a, bu, ce):
    """Per path and mode the second-order section of H_kj(z) = D_kj + sum_i (beta1 z + beta0)/(z^2 - t z + d),
    over the modes some sensor sees and some actuator drives. ``a`` (4, n_b): the ZOH blocks [a11, a12,
    a21, a22]; ``bu`` (J, 2, n_b): each actuator's block input; ``ce`` (K, 2, n_b): each sensor's row.
    Returns beta1, beta0 (K, J, n_kept), t, d (n_kept,) (for K = J = 1 :func:`modal_coefficients`)."""
    a, bu, ce = (np.asarray(x, dtype=float) for x in (a, bu, ce))
    keep = np.any(ce != 0, axis=(0, 1)) & np.any(bu != 0, axis=(0, 1))
    a11, a12, a21, a22 = a[:, keep]
    b0, b1 = bu[None, :, 0, keep], bu[None, :, 1, keep]           # (1, J, n)
    c0, c1 = ce[:, None, 0, keep], ce[:, None, 1, keep]           # (K, 1, n)
    beta0 = c0 * (a12 * b1 - a22 * b0) + c1 * (a21 * b0 - a11 * b1)
    return c0 * b0 + c1 * b1, beta0, a11 + a22, a11 * a22 - a12 * a21


def stack_eigvals(m) -> np.ndarray:
    """(n, M) eigenvalues of the stack m (n, M, M): M <= 2 in closed form (for M = 2 the root of larger
    modulus first, the other det/kappa_1, so that both keep their relative accuracy), else LAPACK."""
    M = m.shape[-1]
    if M == 1:
        return m[:, :, 0].copy()
    if M > 2:
        return np.linalg.eigvals(m)
    tr = m[:, 0, 0] + m[:, 1, 1]
    de = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
    sq = np.sqrt(0.25 * tr * tr - de)
    k1 = 0.5 * tr + np.where((np.conj(tr) * sq).real >= 0.0, sq, -sq)
    safe = np.where(k1 != 0, k1, 1.0)
    return np.stack([k1, np.where(k1 != 0, de / safe, 0.0)], axis=1)


def real_eig_indicator(ev) -> np.ndarray:
    """(n,) real from the eigenvalues ev (n, M): F = prod_l Im kappa_l prod_{l<q} |kappa_l - conj(kappa_q)|^2,
    Res(p, conj p) up to a constant (p the characteristic polynomial): a polynomial in the matrix
    entries and their conjugates, so continuous in theta whatever the order of the eigenvalues; zero
    where an eigenvalue is real, sign (-1)^(M - #{Im kappa > 0}) elsewhere."""
    f = np.prod(ev.imag, axis=1)
    for i in range(ev.shape[1]):
        for q in range(i + 1, ev.shape[1]):
            f = f * np.abs(ev[:, i] - np.conj(ev[:, q])) ** 2
    return f


class _MultiLoop:
    """K(theta) (M x M, M = min(J, K)) and R(theta) of the multichannel loop (module docstring)."""

    def __init__(self, beta1, beta0, t, d, deu, delay, n1, n0, cw):
        K, J, n = beta1.shape
        self.b1, self.b0 = beta1.reshape(K * J, n).T, beta0.reshape(K * J, n).T
        self.t, self.d, self.deu, self.D = t, d, deu, int(delay)
        self.n1, self.n0, self.cw = n1.transpose(2, 1, 0), n0.transpose(2, 1, 0), cw   # (H, J, K)
        self.scale = 1.0

    def k_r(self, theta):
        th = np.asarray(theta, dtype=float)
        z = np.exp(1j * th)[:, None]
        w = 1.0 / ((z - self.t) * z + self.d)                                  # (n_th, n_modes)
        K, J = self.deu.shape
        h = ((z * w) @ self.b1 + w @ self.b0).reshape(-1, K, J) + self.deu      # H(e^{j theta})
        Rh = 2.0 * (np.cos(th)[:, None] - self.cw[None, :])
        q = np.zeros((len(th), J, K), dtype=complex)
        for i in range(len(self.cw)):
            others = np.prod(np.delete(Rh, i, axis=1), axis=1)[:, None, None]
            q += (self.n1[i] * z[:, :, None] + self.n0[i]) * others
        m = h @ q if K <= J else q @ h
        return -np.exp(-1j * (self.D + 1) * th)[:, None, None] * m, np.prod(Rh, axis=1)

    def eig(self, theta):
        """(eigenvalues of K/scale (n, M), F, #{Im kappa > 0}) at the angles ``theta``."""
        ev = stack_eigvals(self.k_r(theta)[0] / self.scale)
        return ev, real_eig_indicator(ev), np.sum(ev.imag > 0.0, axis=1)

    def f(self, theta):
        return self.eig(theta)[1]


def _multi_roots(loop, grid):
    """The angles in (0, pi) where an eigenvalue of K crosses the real axis. Found by the count of
    eigenvalues above the axis on the grid (the M eigenvalues share the factor z^{-D-1}, so they turn
    together and often cross within one grid cell: the count sees both, a product of signs would not);
    a cell whose count changes by 2 or more is halved until each part holds one change (or is 1e-13
    wide: a double crossing, taken at its middle), then each single change is refined by Illinois
    on the continuous :func:`real_eig_indicator`. Dips of the indicator (a pair of crossings in
    opposite senses within a cell) are resampled 64x first, as in :func:`narrowband_bound`.
    Returns (roots, the number of grid points)."""
    _, f, cnt = loop.eig(grid)
    extra = [np.linspace(grid[i - 1], grid[i + 1], 66)[1:-1] for i in _dips(grid, f)]
    if extra:
        grid = np.unique(np.concatenate([grid] + extra))
        _, f, cnt = loop.eig(grid)
    cnt[0], cnt[-1] = cnt[1], cnt[-2]          # at 0 and pi K is real: its real eigenvalues are the ends'
    ch = np.nonzero(cnt[1:] != cnt[:-1])[0]
    a, b, na, nb = grid[ch], grid[ch + 1], cnt[ch], cnt[ch + 1]
    while True:
        split = (np.abs(nb - na) >= 2) & (b - a > 1e-13)
        if not split.any():
            break
        mid = 0.5 * (a[split] + b[split])
        nm = loop.eig(mid)[2]
        a, b = np.r_[a[~split], a[split], mid], np.r_[b[~split], mid, b[split]]
        na, nb = np.r_[na[~split], na[split], nm], np.r_[nb[~split], nm, nb[split]]
    one = np.abs(nb - na) == 1
    roots = [0.5 * (a + b)[np.abs(nb - na) >= 2]]
    a, b = a[one], b[one]
    fa, fb = loop.f(a), loop.f(b)
    ok = fa * fb < 0.0                      # else an end is a root itself (F = 0 there)
    roots.append(np.where(np.abs(fa) <= np.abs(fb), a, b)[~ok])
    if ok.any():
        roots.append(_illinois(loop.f, a[ok], b[ok], fa[ok], fb[ok]))
    return np.concatenate(roots), len(grid)


def multichannel_bound(a, bu, ce, deu, delay, omegas_rad, shat_gains,
                       grid_factor: float = GRID_FACTOR) -> NarrowbandBound:
    """mu_max of the J x K real two-weight narrowband FxLMS loop on the discrete modal plant, exact.

    ``a`` (4, n_b), ``bu`` (J, 2, n_b), ``ce`` (K, 2, n_b): see :func:`multichannel_sections`; ``deu``
    (K, J) the errors' feedthrough of the actuator forces; ``delay`` D >= 0 samples (S = z^{-D} H);
    ``omegas_rad`` (H,) the harmonics [rad/sample] (as in :func:`narrowband_bound`); ``shat_gains``
    (K, J, H) the model gains. Stable iff 0 < mu < mu_max. A root is on the circle at e^{j theta} for
    a real mu exactly where K(theta) (M x M, M = min(J, K), module docstring) has a real eigenvalue
    kappa, mu = R/kappa: the crossings of :func:`_multi_roots` on the grid of :func:`crossing_grid`
    with the grid factor divided by M (M branches), and the real eigenvalues at theta = 0 and pi.
    Notch branches: the M roots at e^{j w_h} leave at the rates -Im(kappa_l(w_h))/(2 sin w_h
    prod_{k!=h} R_k(w_h)) (exact model: eig(S Shat^H)/2); ``branch_rates``: per harmonic the slowest."""
    a, bu, ce = (np.asarray(x, dtype=float) for x in (a, bu, ce))
    deu = np.atleast_2d(np.asarray(deu, dtype=float))
    if a.ndim != 2 or a.shape[0] != 4 or bu.ndim != 3 or ce.ndim != 3 or bu.shape[1:] != (2, a.shape[1]) \
            or ce.shape[1:] != (2, a.shape[1]) or deu.shape != (ce.shape[0], bu.shape[0]):
        raise ControllerInputError("a, bu, ce, deu: shapes a (4, n_b), bu (J, 2, n_b), ce (K, 2, n_b) and deu (K, J) must agree",
                                   parameter="a")
    K, J = deu.shape
    if int(delay) != delay or delay < 0:
        raise ControllerInputError(f"delay: must be an integer >= 0 samples, got {delay}", parameter="delay")
    om = np.atleast_1d(np.asarray(omegas_rad, dtype=float))
    sh = np.asarray(shat_gains, dtype=complex)
    if om.ndim != 1 or len(om) == 0 or sh.shape != (K, J, len(om)):
        raise ControllerInputError(f"omegas_rad: must be 1-D (H >= 1) and shat_gains ({K}, {J}, H)",
                                   parameter="omegas_rad")
    if not (np.all(np.isfinite(om)) and np.all(np.isfinite(sh)) and np.all(np.isfinite(deu))):
        raise ControllerInputError("omegas_rad, shat_gains, deu: must be finite", parameter="omegas_rad")
    cw, th_h = _notch_angles(om, grid_factor)
    beta1, beta0, t, d = multichannel_sections(a, bu, ce)
    D, nh, M = int(delay), len(om), min(J, K)
    n1 = np.real(np.conj(sh) * np.exp(1j * om))
    loop = _MultiLoop(beta1, beta0, t, d, deu, D, n1, -np.real(sh), cw)
    poles = plant_poles(t, d)
    k_h, _ = loop.k_r(th_h)
    rates, refused = _notch_start(np.linalg.eigvals(k_h), cw, th_h, poles)
    if refused is not None:
        return refused
    loop.scale = float(np.max(np.abs(k_h)))           # > 0: the branches move
    xr, n_grid = _multi_roots(loop, crossing_grid(poles, D, nh, grid_factor / M))
    ends = np.array([0.0, math.pi])
    kx, Rx = loop.k_r(np.concatenate([xr, ends]))
    kx[-2:] = kx[-2:].real                             # K(0), K(pi) are real
    ev = np.linalg.eigvals(kx)                         # (n_roots + 2, M)
    rel = np.abs(ev.imag) / np.maximum(np.abs(ev), 1e-300)
    # at a root its most real eigenvalue and any other real to 1e-9 (two crossing at one theta); at 0, pi all real
    real = (rel <= 1e-9) | np.concatenate([rel[:-2] == np.min(rel[:-2], axis=1, keepdims=True),
                                           np.zeros((2, M), dtype=bool)])
    with np.errstate(divide="ignore", invalid="ignore"):
        mu = np.where(real, Rx[:, None] / ev.real, np.nan)
    th = np.repeat(np.concatenate([xr, ends])[:, None], M, axis=1)
    return _first(mu.ravel(), th.ravel(), rates, n_grid)
