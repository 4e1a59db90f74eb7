"""The plain-Python reference twins of the numba kernels and of the fast code they replaced: slow,
written for reading, and run by the tests (kernel against twin on small inputs) and the benchmarks
(the answer check beside the timing). Nothing on a production path imports this module
(tests/test_layout.py). One module for the three layers' twins: avc may import plant and controllers,
which may import neither avc nor each other, so the twins of all three can live here only.

* the fused closed loop :func:`avc.engine.kernel.loop_kernel`: :func:`loop_reference` (and
  :func:`lagrange_grid`, the run-up's gain interpolation);
* the controllers' standalone kernels (``controllers/_kernels.py``): :func:`fxlms_fir_batch`,
  :func:`narrowband_batch`, :func:`phasor_lms_batch`, :func:`nlms_identify`;
* the stability bounds: :func:`phasor_a_max_bisect` (root bisection of the phasor bound),
  :func:`exact_mu_max_dense` (dense-eigenvalue bisection of the narrowband loop's mu_max);
* the gear-pair absorber (``plant/_absorber_kernels.py``): :func:`rhs_eq2_reference`,
  :func:`rhs_paper_reference`, :func:`absorber_rk4_reference`;
* the rotor with the absorber (``plant/_absorber_rotor_kernels.py``): :func:`rotor_absorber_rk4_reference`.
"""
from __future__ import annotations

import math

import numpy as np

from avc.engine.paths import notch_loop_matrix
from avc.engine.records import FORM_FIR, FORM_NB, ID_ONLINE, PHASOR_RESYNC, LoopRecords
from controllers.fxlms import (FirRecords, IdentificationRecords, NarrowbandRecords, PhasorRecords,
                               phasor_root_radius)
from plant.absorber.sim import PARAM_SLOTS


# ------------------------------------------------------------------------------------------------
# the fused closed loop (avc.engine.kernel.loop_kernel)
# ------------------------------------------------------------------------------------------------
def lagrange_grid(table, u):
    """Cubic Lagrange interpolation of ``table`` (n_grid, ...) at grid position u (node k at u = k)
    from the 4 nodes k0 .. k0 + 3 around it, k0 = floor(u) - 1 clipped to the table."""
    n = table.shape[0]
    k0 = min(max(int(math.floor(u)) - 1, 0), n - 4)
    x = u - (k0 + 1)
    wa = -x * (x - 1.0) * (x - 2.0) / 6.0
    wb = (x + 1.0) * (x - 1.0) * (x - 2.0) / 2.0
    wc = -(x + 1.0) * x * (x - 2.0) / 2.0
    wd = (x + 1.0) * x * (x - 1.0) / 6.0
    return wa * table[k0] + wb * table[k0 + 1] + wc * table[k0 + 2] + wd * table[k0 + 3]


def _hist(seq, length):
    """[x(n), x(n-1), ..., x(n-length+1)] of a list whose last element is x(n), zeros before."""
    return np.array([seq[-1 - k] if k < len(seq) else 0.0 for k in range(length)])


def loop_reference(plant, signals, model, settings, switches=None) -> LoopRecords:
    """Twin of :func:`avc.engine.kernel.loop_kernel`: the same arguments and records, no numba, explicit
    histories. Matrix forms: the plant state steps as s(n+1) = A s(n) + B_u f + B_d d + tone increments,
    the controller from explicit reference histories instead of double buffers. Slow (the tests use a
    few hundred samples)."""
    a = np.asarray(plant.a)
    J, K, nd, nt = plant.bu.shape[0], plant.ce.shape[0], plant.bd.shape[0], plant.tone.shape[0]
    N, nh = len(signals.phase), len(signals.harm)
    L, M, dc = settings.taps, model.shat.shape[2], settings.delay
    has_d, has_x = signals.d.shape[0] > 0, signals.xref.shape[0] > 0
    has_m1, has_m2, has_v = signals.m1.shape[1] > 0, signals.m2.shape[0] > 0, signals.v.shape[0] > 0
    g_ps = model.g_re.shape[3] > 1
    s = np.zeros((2, a.shape[1]))
    weights = np.array(model.w0, dtype=float)
    shat = np.array(model.shat, dtype=float)
    b1 = np.array([float(np.sum(plant.cx[j] * plant.bu[j])) for j in range(J)])
    cmd = [[] for _ in range(J)]                    # u_j + v_j history (the delay lines)
    xs, vs = [], [[] for _ in range(J)]
    rh = [[[] for _ in range(J)] for _ in range(K)]  # FIR filtered references r_kj
    ch = [[[], []] for _ in range(nh)]             # narrowband cos/sin histories (FIR models)
    lc = np.zeros(N // settings.lc_block + 1)
    ndc = N // settings.dec + 1
    e_dec, f_dec, x_dec = np.zeros((ndc, K)), np.zeros((ndc, J)), np.zeros((ndc, J))
    ntl = max(N - settings.n_tail, 0)
    tail_e, tail_y = np.zeros((ntl, K)), np.zeros((ntl, K))
    tail_f, tail_x = np.zeros((ntl, J)), np.zeros((ntl, J))
    nwh = N // settings.w_dec + 1 if settings.w_dec > 0 else 0
    w_hist = np.zeros((nwh, J, weights.shape[1]))
    n_sat = np.zeros(2, dtype=np.int64)
    # the tones' (cos, sin) of this sample (the kernel's step 2: rotated between resyncs at a constant speed);
    # a reference harmonic of a tone's order takes that tone's (passes.harmonic)
    rot = ([(math.cos(q * settings.phase_step), math.sin(q * settings.phase_step)) for q in plant.tone_order]
           if settings.phase_step != 0.0 else None)
    phasor = [(1.0, 0.0)] * nt
    h_tone = [next((t for t in range(nt) if plant.tone_order[t] == signals.harm[h]), -1) for h in range(nh)]

    def harmonic(h, n):
        if h_tone[h] >= 0:
            return phasor[h_tone[h]]
        return math.cos(signals.harm[h] * signals.phase[n]), math.sin(signals.harm[h] * signals.phase[n])

    def out(rows, du, dd, f, dn):
        return np.array([float(np.sum(rows[r] * s)) + float(du[r] @ f) + (float(dd[r] @ dn) if has_d else 0.0)
                         for r in range(rows.shape[0])])

    def done(n, div):
        return LoopRecords(block_error_energy=lc, error=e_dec, force=f_dec, actuator_displacement=x_dec,
                           tail_error=tail_e, tail_force=tail_f, tail_displacement=tail_x, tail_physical_error=tail_y,
                           weights=weights, path_models=shat, n_done=n, diverged=div, n_saturated=n_sat,
                           weight_history=w_hist)

    guard = settings.g_l1.shape[0] > 0 and has_d
    pk = np.zeros(nd)
    e_lim, u_lim = settings.e_lim, settings.u_lim

    def limits():    # records.LoopSettings: the causal limits from the peaks so far
        D = max(1e-30, max(float(settings.g_l1[k] @ pk) for k in range(settings.g_l1.shape[0])))
        return settings.e_lim + settings.e_scale * D, max(settings.u_lim, settings.u_scale * D + 1e-300)

    if guard:
        e_lim, u_lim = limits()
    sw = switches
    for n in range(N):
        k_sw = np.nonzero(np.asarray(sw.at) == n)[0] if sw is not None else ()
        if len(k_sw):    # another plant from this instant on (records.PlantSwitches): the state mapped onto it
            k = int(k_sw[0])
            plant = plant._replace(a=sw.a[k], bu=sw.bu[k], bd=sw.bd[k], ce=sw.ce[k], deu=sw.deu[k], ded=sw.ded[k],
                                   cx=sw.cx[k], dxu=sw.dxu[k], dxd=sw.dxd[k], tone=sw.tone[k])
            if sw.transfer.shape[1]:
                s = (np.asarray(sw.transfer[k]) @ s.reshape(-1)).reshape(2, -1)
            a = np.asarray(plant.a)
            b1 = np.array([float(np.sum(plant.cx[j] * plant.bu[j])) for j in range(J)])
        dn = np.asarray(signals.d[n]) if has_d else np.zeros(nd)
        if guard:
            if not np.all(np.isfinite(dn)):
                return done(n, True)
            pk = np.maximum(pk, np.abs(dn))
            e_lim, u_lim = limits()
        f = np.array([cmd[j][n - dc] if n - dc >= 0 else 0.0 for j in range(J)])
        f0 = f.copy()
        f = np.clip(f, -np.asarray(settings.f_sat), np.asarray(settings.f_sat))
        n_sat[0] += int(np.sum(f != f0))
        if settings.v_lim:
            for j in range(J):
                if settings.kp[j] == 0.0:
                    continue
                x0 = float(np.sum(plant.cx[j] * s)) + float(plant.dxd[j] @ dn) + sum(
                    plant.dxu[j, jj] * f[jj] for jj in range(J) if jj != j)
                kx = 1.0 + settings.kp[j] * plant.dxu[j, j]
                lo, hi = settings.kp[j] * (settings.s_lo[j] - x0) / kx, settings.kp[j] * (settings.s_hi[j] - x0) / kx
                f1 = lo if f[j] < lo else (hi if f[j] > hi else f[j])
                n_sat[1] += int(f1 != f[j])
                f[j] = f1
        y = out(plant.ce, plant.deu, plant.ded, f, dn)
        xr = out(plant.cx, plant.dxu, plant.dxd, f, dn)
        A = np.array([[a[0], a[1]], [a[2], a[3]]])        # (2, 2, nb)
        s = np.einsum("rcb,cb->rb", A, s) + np.einsum("jrb,j->rb", plant.bu, f) + np.einsum("drb,d->rb", plant.bd, dn)
        for t in range(nt):
            if rot is None or n % PHASOR_RESYNC == 0:
                arg = plant.tone_order[t] * signals.phase[n]
                phasor[t] = (math.cos(arg), math.sin(arg))
            else:
                (c0, s0_), (rc_, rs_) = phasor[t], rot[t]
                phasor[t] = (c0 * rc_ - s0_ * rs_, s0_ * rc_ + c0 * rs_)
            c_, s_ = phasor[t]
            g = (lagrange_grid(plant.tone_grid[t], plant.grid_u0 + n * plant.grid_du) if plant.tone_grid.shape[1]
                 else plant.tone[t])
            s = s + np.array([g[0] * c_ - g[1] * s_, g[2] * c_ - g[3] * s_])
        if settings.v_lim:
            for j in range(J):
                if settings.kp[j] == 0.0:
                    continue
                x1 = float(np.sum(plant.cx[j] * s))
                kb = 1.0 + settings.kp[j] * b1[j]
                hi2 = settings.kp[j] * (settings.s_hi[j] - x1 + b1[j] * f[j]) / kb
                lo2 = settings.kp[j] * (settings.s_lo[j] - x1 + b1[j] * f[j]) / kb
                f2 = hi2 if f[j] > hi2 else (lo2 if f[j] < lo2 else f[j])
                if f2 != f[j]:
                    n_sat[1] += 1
                    df = f2 - f[j]
                    s = s + plant.bu[j] * df
                    y = y + plant.deu[:, j] * df
                    xr = xr + plant.dxu[:, j] * df
                    f[j] = f2
        e = y + (np.asarray(signals.m2[n]) if has_m2 else 0.0)
        if not np.all(np.abs(e) <= e_lim):
            return done(n, True)
        vn = np.asarray(signals.v[n], dtype=float) if has_v else np.zeros(J)
        if settings.id_mode > 0:
            for j in range(J):
                vs[j].append(vn[j])
            if settings.id_mode == ID_ONLINE or n < settings.n_on:
                vv = [_hist(vs[j], M) for j in range(J)]
                en = settings.eps + sum(float(x @ x) for x in vv)
                for k in range(K):
                    fk = e[k] - sum(float(shat[k, j] @ vv[j]) for j in range(J))
                    for j in range(J):
                        mu_i = settings.mu_id if n < settings.n_on else settings.mu_online
                        shat[k, j] = shat[k, j] + mu_i * fk / en * vv[j]
        u = np.zeros(J)
        if settings.form == FORM_FIR:
            xn = float(signals.xref[n]) if has_x else sum(harmonic(h, n)[0] for h in range(nh))
            xn += float(signals.m1[0, n]) if has_m1 else 0.0
            xs.append(xn)
            xv = _hist(xs, max(L, M))
            for k in range(K):
                for j in range(J):
                    rh[k][j].append(float(signals.rhat[k, j, n]) if signals.rhat.shape[2]
                                    else float(shat[k, j] @ xv[:M]))
            if n >= settings.n_on:
                rv = [[_hist(rh[k][j], L) for j in range(J)] for k in range(K)]
                nrm = sum(float(rv[k][j] @ rv[k][j]) for k in range(K) for j in range(J))
                g = settings.mu / (settings.eps + nrm) if settings.normalized else settings.mu
                for j in range(J):
                    u[j] = float(weights[j] @ xv[:L])
                    weights[j] = settings.leak[j] * weights[j] - sum(g * e[k] * rv[k][j] for k in range(K))
        elif settings.form == FORM_NB:
            cn = np.array([harmonic(h, n)[0] for h in range(nh)])
            sn = np.array([harmonic(h, n)[1] for h in range(nh)])
            if has_m1:
                cn = cn + signals.m1[0::2, n]
                sn = sn + signals.m1[1::2, n]
            u = np.array([float(weights[j, :nh] @ cn + weights[j, nh:] @ sn) for j in range(J)])
            rc, rs = np.zeros((K, J, nh)), np.zeros((K, J, nh))
            for h in range(nh):
                ch[h][0].append(cn[h])
                ch[h][1].append(sn[h])
                for k in range(K):
                    for j in range(J):
                        if settings.shat_fir:
                            rc[k, j, h] = float(shat[k, j] @ _hist(ch[h][0], M))
                            rs[k, j, h] = float(shat[k, j] @ _hist(ch[h][1], M))
                        else:
                            gk = n if g_ps else 0
                            gr, gi = model.g_re[k, j, h, gk], model.g_im[k, j, h, gk]
                            rc[k, j, h], rs[k, j, h] = gr * cn[h] - gi * sn[h], gi * cn[h] + gr * sn[h]
            if n >= settings.n_on:
                nrm = float(np.sum(rc ** 2 + rs ** 2))
                g = settings.mu / (settings.eps + nrm) if settings.normalized else settings.mu
                eu = e
                if settings.modified:   # e_mod = e - Shat * (u + v) + w . r_hat (the weights before the update)
                    went = [_hist(cmd[j] + [u[j] + vn[j]], M) for j in range(J)]
                    eu = np.array([e[k] + sum(float(weights[j, :nh] @ rc[k, j] + weights[j, nh:] @ rs[k, j])
                                              - float(shat[k, j] @ went[j]) for j in range(J)) for k in range(K)])
                for j in range(J):
                    weights[j, :nh] = settings.leak[j] * weights[j, :nh] - sum(g * eu[k] * rc[k, j] for k in range(K))
                    weights[j, nh:] = settings.leak[j] * weights[j, nh:] - sum(g * eu[k] * rs[k, j] for k in range(K))
            else:
                u = np.zeros(J)
        if not np.all(np.abs(u) <= u_lim):
            return done(n, True)
        for j in range(J):
            cmd[j].append(u[j] + vn[j])
        lc[n // settings.lc_block] += float(e @ e)
        if n % settings.dec == 0:
            e_dec[n // settings.dec], f_dec[n // settings.dec], x_dec[n // settings.dec] = e, f, xr
        if n >= settings.n_tail:
            kt = n - settings.n_tail
            tail_e[kt], tail_y[kt], tail_f[kt], tail_x[kt] = e, y, f, xr
        if nwh and n % settings.w_dec == 0:
            w_hist[n // settings.w_dec] = weights
    return done(N, False)


# ------------------------------------------------------------------------------------------------
# the controllers' standalone kernels (controllers._kernels): explicit histories, no double buffers
# ------------------------------------------------------------------------------------------------
def _hist_at(seq, n, length):
    """[seq[n], seq[n-1], ..., seq[n-length+1]] with zeros before the start."""
    return np.array([seq[n - k] if n - k >= 0 else 0.0 for k in range(length)])


def fxlms_fir_batch(x, d, s, shat, L, mu, beta, eps, normalized, m2):
    n_s = len(x)
    w = np.zeros(L)
    e = np.zeros(n_s)
    u = np.zeros(n_s)
    r = np.zeros(n_s)
    for n in range(n_s):
        u[n] = float(np.dot(w, _hist_at(x, n, L)))
        e[n] = d[n] + float(np.dot(s, _hist_at(u, n, len(s)))) + (m2[n] if len(m2) else 0.0)
        r[n] = float(np.dot(shat, _hist_at(x, n, len(shat))))
        rv = _hist_at(r, n, L)
        g = mu / (eps + float(rv @ rv)) if normalized else mu
        w = (1.0 - mu * beta) * w - g * e[n] * rv
    return FirRecords(error=e, command=u, weights=w)


def narrowband_batch(c, sn, d, s, g_re, g_im, mu, beta, eps, normalized, m2):
    nh, n_s = c.shape
    a = np.zeros(nh)
    b = np.zeros(nh)
    e = np.zeros(n_s)
    u = np.zeros(n_s)
    for n in range(n_s):
        u[n] = float(a @ c[:, n] + b @ sn[:, n])
        e[n] = d[n] + float(np.dot(s, _hist_at(u, n, len(s)))) + (m2[n] if len(m2) else 0.0)
        rc = g_re * c[:, n] - g_im * sn[:, n]
        rs = g_im * c[:, n] + g_re * sn[:, n]
        g = mu / (eps + float(rc @ rc + rs @ rs)) if normalized else mu
        a = (1.0 - mu * beta) * a - g * e[n] * rc
        b = (1.0 - mu * beta) * b - g * e[n] * rs
    return NarrowbandRecords(error=e, command=u, a=a, b=b)


def phasor_lms_batch(d_c, s_c, shat_c, delay, mu, beta, amp, n_steps, w0):
    wh = [complex(w0)]
    eh = []
    for n in range(n_steps):
        ud = wh[n - delay] * amp if n - delay >= 0 else 0j
        en = d_c + s_c * ud
        eh.append(en)
        wh.append((1.0 - mu * beta) * wh[n] - mu * np.conj(shat_c) * amp * en)
    return PhasorRecords(weights=np.array(wh), errors=np.array(eh))


def nlms_identify(v, y, m, mu_bar, eps):
    sh = np.zeros(m)
    f = np.zeros(len(v))
    for n in range(len(v)):
        vv = _hist_at(v, n, m)
        f[n] = y[n] - float(sh @ vv)
        sh = sh + mu_bar * f[n] * vv / (eps + float(vv @ vv))
    return IdentificationRecords(path_model=sh, residual=f)


# ------------------------------------------------------------------------------------------------
# the stability bounds (the code they were replaced by is checked against them)
# ------------------------------------------------------------------------------------------------
def phasor_a_max_bisect(delay: int, phase_error_rad: float = 0.0) -> float:
    """The former ``controllers.fxlms.phasor_a_max``: 80 bisection steps on the largest root radius of
    z^{D+1} - z^D + a e^{j phi} (0 for |phi| >= 90 deg)."""
    D = int(delay)
    phi = float(phase_error_rad)
    if abs(phi) >= np.pi / 2:
        return 0.0
    if phi == 0.0:
        return 2.0 * math.sin(math.pi / (2.0 * (2 * D + 1)))
    lo, hi = 0.0, 2.0 * math.sin(math.pi / (2.0 * (2 * D + 1))) * 1.0001 + 1e-12
    hi = max(hi, 2.0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if phasor_root_radius(D, mid, phi) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


def spectral_radius(A) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def exact_mu_max_dense(lp, omegas_rad, shat_gains, delay_samples: int = 1, mu_guess: float = 1.0) -> float:
    """The dense-eigenvalue mu_max of the narrowband loop (on the engine's loop arrays ``lp``): bisection (to
    0.1 %, from below) on the spectral radius of :func:`avc.engine.paths.notch_loop_matrix`; 0 if no mu > 0
    is stable."""
    def stable(mu):
        return spectral_radius(notch_loop_matrix(lp, omegas_rad, shat_gains, mu, delay_samples)) < 1.0 - 1e-12

    lo, hi = 0.0, float(mu_guess)
    while stable(hi):
        lo, hi = hi, hi * 4.0
        if hi > 1e30:
            return math.inf
    if lo == 0.0:
        tiny = hi
        for _ in range(60):
            tiny *= 0.25
            if stable(tiny):
                lo = tiny
                break
        else:
            return 0.0
        hi = lo * 4.0
    while hi / lo > 1.001:
        mid = math.sqrt(lo * hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


# ------------------------------------------------------------------------------------------------
# the gear-pair absorber (plant._absorber_kernels): matrix form of Eq. (6), same state and parameter vector
# ------------------------------------------------------------------------------------------------
def rhs_eq2_reference(t: float, y: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Eq. (6) M(x) X'' = F − C X' − K X solved with numpy, same state and parameter vector as the
    kernel (absolute θ = reference rotation + φ). Plain Python, slow: for checks only."""
    K = PARAM_SLOTS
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
    K = PARAM_SLOTS
    w, tr = pv[K.WDRIVE], pv[K.TRAMP]
    if tr > 0.0 and t < tr:
        th, thd, thdd = 0.5 * w * t * t / tr, w * t / tr, w / tr
    else:
        th, thd, thdd = w * (t - 0.5 * tr), w, 0.0
    return th - pv[K.WREF] * t, thd - pv[K.WREF], thdd


def rhs_paper_reference(t: float, y: np.ndarray, pv: np.ndarray) -> np.ndarray:
    """Plain-Python RHS of Eqs. (12)-(13) written in modal form (ω1(t)^2 = km(t)/me, ξ1 from cm)."""
    K = PARAM_SLOTS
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
    # y2'' + 2ξ1ω1 (y2' − y2e') + ω1^2 (y2 − y2e)
    #     = −(1/Ig*)[Tg + (2mrx + mx^2) y2'' + 2 m x'(x+r)(MbarΩ + y2')]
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


def absorber_rk4_reference(y0, t0, h, n_steps, pv, model="eq2"):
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
            if pv[PARAM_SLOTS.DRIVE] == 1.0:
                y[0], y[3], _ = _prescribed_py(tn, pv)
            if pv[PARAM_SLOTS.LOCK] == 1.0:
                y[2] = y[5] = 0.0
        elif pv[PARAM_SLOTS.LOCK] == 1.0:
            y[1] = y[3] = 0.0
        out.append(y.copy())
    return np.array(out)


# ------------------------------------------------------------------------------------------------
# the rotor with the absorber (plant._absorber_rotor_kernels)
# ------------------------------------------------------------------------------------------------
def rotor_absorber_rk4_reference(ra, q0, qd0, x0, xd0, h, n_steps, amps, phases, wm, kind=0,
                                 locked=False, undamped=False):
    """Twin of :func:`plant._absorber_rotor_kernels.rk4_rotor_absorber` on ``ra``
    (:class:`plant.absorber_rotor.RotorAbsorber`): the state (q, q', x, x') after ``n_steps`` RK4 steps."""
    w = ra.modes.omega_rad_s[ra.keep]
    z = np.zeros_like(w) if undamped else ra.modes.zeta[ra.keep]
    c = 0.0 if undamped else ra.c_n_s_per_m
    pg, b = ra.phi_g, ra.b_te
    g = pg @ pg
    m, r, k = ra.mass_kg, ra.radius_m, ra.k_n_per_m

    def f(t, y):
        n = len(w)
        q, qd, x, xd = y[:n], y[n:2 * n], y[2 * n], y[2 * n + 1]
        e = amps[0] if kind == 1 else sum(a * np.cos((j + 1) * wm * t + p)
                                          for j, (a, p) in enumerate(zip(amps, phases)))
        qdd = -w ** 2 * q - 2 * z * w * qd + b * e
        thd = pg @ qd
        if locked:
            return np.concatenate([qd, qdd, [0.0, 0.0]])
        a = m * x * x + 2 * m * r * x
        ta = -(a * (pg @ qdd) + 2 * m * (r + x) * xd * thd) / (1 + a * g)
        qdd = qdd + pg * ta
        xdd = (-c * xd - k * x + m * (r + x) * thd ** 2) / m
        return np.concatenate([qd, qdd, [xd, xdd]])

    y = np.concatenate([q0, qd0, [x0, xd0]])
    for s in range(n_steps):
        t = s * h
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + h / 2, y + h / 2 * k2)
        k4 = f(t + h, y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    n = len(w)
    return y[:n], y[n:2 * n], y[2 * n], y[2 * n + 1]


# ------------------------------------------------------------------------------------------------
# broadband FIR FxLMS (avc.engine.broadband, avc.engine.filtered)
# ------------------------------------------------------------------------------------------------
def modal_filter_reference(a, bu, ce, deu, x, delay):
    """Twin of :func:`avc.engine.filtered.modal_filter`: each 2x2 block stepped as a matrix, sample by sample."""
    J, K, nb, N = bu.shape[0], ce.shape[0], a.shape[1], len(x)
    out = np.zeros((K, J, N))
    for j in range(J):
        s = np.zeros((nb, 2))
        for n in range(delay, N):
            f = float(x[n - delay])
            for k in range(K):
                out[k, j, n] = deu[k, j] * f + sum(ce[k, 0, i] * s[i, 0] + ce[k, 1, i] * s[i, 1] for i in range(nb))
            for i in range(nb):
                A = np.array([[a[0, i], a[1, i]], [a[2, i], a[3, i]]])
                s[i] = A @ s[i] + bu[j, :, i] * f
    return out


def textbook_fxlms(ad, bd, bu, c, dd, du, x, d, taps, mu, delay=1, leak=0.0, normalized=False, eps=1.0,
                   model=None):
    """The textbook filtered-x LMS on a dense discrete state space, for the broadband tests.

    Plant x_p(n+1) = ad x_p + bd d(n) + bu f(n), error e(n) = c x_p + dd d(n) + du f(n), the command
    applied ``delay`` samples after it is computed, f(n) = u(n - delay). The filtered reference
    r_kj(n) = (S_kj x)(n) by the same model (ad, bu[:, j], c[k], du[k, j]) stepped on x delayed by
    ``delay``; u_j(n) = sum_l w_jl x(n - l) with the weights before the update; then
    w_j <- (1 - mu leak) w_j - mu_eff sum_k e_k(n) [r_kj(n), ..., r_kj(n - L + 1)], mu_eff = mu or
    mu / (eps + sum_kj ||r_kj||^2). ``model`` (ad, bu, c, du) of another state space: the filtered
    reference by that model instead. Returns (e (N, K), f (N, J), w (J, L))."""
    am, bm, cm, dm = (ad, bu, c, du) if model is None else model
    N, K, J, L = len(x), c.shape[0], bu.shape[1], int(taps)
    xp = np.zeros(ad.shape[0])
    xs = [np.zeros(am.shape[0]) for _ in range(J)]       # the model's state per actuator
    w = np.zeros((J, L))
    r = np.zeros((K, J, N))
    u_hist = np.zeros((N, J))
    e_out, f_out = np.zeros((N, K)), np.zeros((N, J))
    for n in range(N):
        f = u_hist[n - delay] if n >= delay else np.zeros(J)
        e = c @ xp + dd @ d[n] + du @ f
        xp = ad @ xp + bd @ d[n] + bu @ f
        xd = float(x[n - delay]) if n >= delay else 0.0
        for j in range(J):
            r[:, j, n] = cm @ xs[j] + dm[:, j] * xd
            xs[j] = am @ xs[j] + bm[:, j] * xd
        xv = np.array([x[n - m] if n >= m else 0.0 for m in range(L)])
        rv = np.array([[[r[k, j, n - m] if n >= m else 0.0 for m in range(L)] for j in range(J)] for k in range(K)])
        g = mu / (eps + float(np.sum(rv ** 2))) if normalized else mu
        u = w @ xv
        for j in range(J):
            w[j] = (1.0 - mu * leak) * w[j] - g * sum(e[k] * rv[k, j] for k in range(K))
        u_hist[n] = u
        e_out[n], f_out[n] = e, f
    return e_out, f_out, w
