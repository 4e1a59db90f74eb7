"""Plain-Python twin of :func:`avc.engine.kernel.loop_kernel` (no numba, explicit histories).

Same arguments and returns; written for reading, slow (the tests use a few hundred samples). Matrix
forms: the plant state is stepped as s(n+1) = A s(n) + B_u f + B_d d + tone increments, the
controller from explicit reference histories instead of double buffers.
"""
from __future__ import annotations

import math

import numpy as np

from avc.engine.kernel import FORM_FIR, FORM_NB, ID_ONLINE
from avc.engine.records import PHASOR_RESYNC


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


def loop_reference(P, S, Mo, St):
    a = np.asarray(P.a)
    J, K, nd, nt = P.bu.shape[0], P.ce.shape[0], P.bd.shape[0], P.tone.shape[0]
    N, nh = len(S.phase), len(S.harm)
    L, M, dc = St.taps, Mo.shat.shape[2], St.delay
    has_d, has_x = S.d.shape[0] > 0, S.xref.shape[0] > 0
    has_m1, has_m2, has_v = S.m1.shape[1] > 0, S.m2.shape[0] > 0, S.v.shape[0] > 0
    g_ps = Mo.g_re.shape[3] > 1
    s = np.zeros((2, a.shape[1]))
    w = np.array(Mo.w0, dtype=float)
    sh = np.array(Mo.shat, dtype=float)
    b1 = np.array([float(np.sum(P.cx[j] * P.bu[j])) for j in range(J)])
    cmd = [[] for _ in range(J)]                    # u_j + v_j history (the delay lines)
    xs, vs = [], [[] for _ in range(J)]
    rh = [[[] for _ in range(J)] for _ in range(K)]  # FIR filtered references r_kj
    ch = [[[], []] for _ in range(nh)]             # narrowband cos/sin histories (FIR models)
    lc = np.zeros(N // St.lc_block + 1)
    ndc = N // St.dec + 1
    e_dec, f_dec, x_dec = np.zeros((ndc, K)), np.zeros((ndc, J)), np.zeros((ndc, J))
    ntl = max(N - St.n_tail, 0)
    tail_e, tail_y = np.zeros((ntl, K)), np.zeros((ntl, K))
    tail_f, tail_x = np.zeros((ntl, J)), np.zeros((ntl, J))
    nwh = N // St.w_dec + 1 if St.w_dec > 0 else 0
    w_hist = np.zeros((nwh, J, w.shape[1]))
    n_sat = np.zeros(2, dtype=np.int64)
    # the tones' (cos, sin) of this sample (the kernel's step 2: rotated between resyncs at a constant speed);
    # a reference harmonic of a tone's order takes that tone's (passes.harmonic)
    rot = ([(math.cos(q * St.phase_step), math.sin(q * St.phase_step)) for q in P.tone_order]
           if St.phase_step != 0.0 else None)
    phasor = [(1.0, 0.0)] * nt
    h_tone = [next((t for t in range(nt) if P.tone_order[t] == S.harm[h]), -1) for h in range(nh)]

    def harmonic(h, n):
        if h_tone[h] >= 0:
            return phasor[h_tone[h]]
        return math.cos(S.harm[h] * S.phase[n]), math.sin(S.harm[h] * S.phase[n])

    def out(rows, du, dd, f, dn):
        return np.array([float(np.sum(rows[r] * s)) + float(du[r] @ f) + (float(dd[r] @ dn) if has_d else 0.0)
                         for r in range(rows.shape[0])])

    def done(n, div):
        return (lc, e_dec, f_dec, x_dec, tail_e, tail_f, tail_x, tail_y, w, sh, n, div, n_sat, w_hist)

    guard = St.g_l1.shape[0] > 0 and has_d
    pk = np.zeros(nd)
    e_lim, u_lim = St.e_lim, St.u_lim

    def limits():    # records.LoopSettings: the causal limits from the peaks so far
        D = max(1e-30, max(float(St.g_l1[k] @ pk) for k in range(St.g_l1.shape[0])))
        return St.e_lim + St.e_scale * D, max(St.u_lim, St.u_scale * D + 1e-300)

    if guard:
        e_lim, u_lim = limits()
    for n in range(N):
        dn = np.asarray(S.d[n]) if has_d else np.zeros(nd)
        if guard:
            if not np.all(np.isfinite(dn)):
                return done(n, True)
            pk = np.maximum(pk, np.abs(dn))
            e_lim, u_lim = limits()
        f = np.array([cmd[j][n - dc] if n - dc >= 0 else 0.0 for j in range(J)])
        f0 = f.copy()
        f = np.clip(f, -np.asarray(St.f_sat), np.asarray(St.f_sat))
        n_sat[0] += int(np.sum(f != f0))
        if St.v_lim:
            for j in range(J):
                if St.kp[j] == 0.0:
                    continue
                x0 = float(np.sum(P.cx[j] * s)) + float(P.dxd[j] @ dn) + sum(
                    P.dxu[j, jj] * f[jj] for jj in range(J) if jj != j)
                kx = 1.0 + St.kp[j] * P.dxu[j, j]
                lo, hi = St.kp[j] * (St.s_lo[j] - x0) / kx, St.kp[j] * (St.s_hi[j] - x0) / kx
                f1 = lo if f[j] < lo else (hi if f[j] > hi else f[j])
                n_sat[1] += int(f1 != f[j])
                f[j] = f1
        y = out(P.ce, P.deu, P.ded, f, dn)
        xr = out(P.cx, P.dxu, P.dxd, f, dn)
        A = np.array([[a[0], a[1]], [a[2], a[3]]])        # (2, 2, nb)
        s = np.einsum("rcb,cb->rb", A, s) + np.einsum("jrb,j->rb", P.bu, f) + np.einsum("drb,d->rb", P.bd, dn)
        for t in range(nt):
            if rot is None or n % PHASOR_RESYNC == 0:
                phasor[t] = (math.cos(P.tone_order[t] * S.phase[n]), math.sin(P.tone_order[t] * S.phase[n]))
            else:
                (c0, s0_), (rc_, rs_) = phasor[t], rot[t]
                phasor[t] = (c0 * rc_ - s0_ * rs_, s0_ * rc_ + c0 * rs_)
            c_, s_ = phasor[t]
            g = lagrange_grid(P.tone_grid[t], P.grid_u0 + n * P.grid_du) if P.tone_grid.shape[1] else P.tone[t]
            s = s + np.array([g[0] * c_ - g[1] * s_, g[2] * c_ - g[3] * s_])
        if St.v_lim:
            for j in range(J):
                if St.kp[j] == 0.0:
                    continue
                x1 = float(np.sum(P.cx[j] * s))
                kb = 1.0 + St.kp[j] * b1[j]
                hi2 = St.kp[j] * (St.s_hi[j] - x1 + b1[j] * f[j]) / kb
                lo2 = St.kp[j] * (St.s_lo[j] - x1 + b1[j] * f[j]) / kb
                f2 = hi2 if f[j] > hi2 else (lo2 if f[j] < lo2 else f[j])
                if f2 != f[j]:
                    n_sat[1] += 1
                    df = f2 - f[j]
                    s = s + P.bu[j] * df
                    y = y + P.deu[:, j] * df
                    xr = xr + P.dxu[:, j] * df
                    f[j] = f2
        e = y + (np.asarray(S.m2[n]) if has_m2 else 0.0)
        if not np.all(np.abs(e) <= e_lim):
            return done(n, True)
        vn = np.asarray(S.v[n], dtype=float) if has_v else np.zeros(J)
        if St.id_mode > 0:
            for j in range(J):
                vs[j].append(vn[j])
            if St.id_mode == ID_ONLINE or n < St.n_on:
                vv = [_hist(vs[j], M) for j in range(J)]
                en = St.eps + sum(float(x @ x) for x in vv)
                for k in range(K):
                    fk = e[k] - sum(float(sh[k, j] @ vv[j]) for j in range(J))
                    for j in range(J):
                        mu_i = St.mu_id if n < St.n_on else St.mu_online
                        sh[k, j] = sh[k, j] + mu_i * fk / en * vv[j]
        u = np.zeros(J)
        if St.form == FORM_FIR:
            xn = float(S.xref[n]) if has_x else sum(harmonic(h, n)[0] for h in range(nh))
            xn += float(S.m1[0, n]) if has_m1 else 0.0
            xs.append(xn)
            xv = _hist(xs, max(L, M))
            for k in range(K):
                for j in range(J):
                    rh[k][j].append(float(sh[k, j] @ xv[:M]))
            if n >= St.n_on:
                rv = [[_hist(rh[k][j], L) for j in range(J)] for k in range(K)]
                nrm = sum(float(rv[k][j] @ rv[k][j]) for k in range(K) for j in range(J))
                g = St.mu / (St.eps + nrm) if St.normalized else St.mu
                for j in range(J):
                    u[j] = float(w[j] @ xv[:L])
                    w[j] = St.leak[j] * w[j] - sum(g * e[k] * rv[k][j] for k in range(K))
        elif St.form == FORM_NB:
            cn = np.array([harmonic(h, n)[0] for h in range(nh)])
            sn = np.array([harmonic(h, n)[1] for h in range(nh)])
            if has_m1:
                cn = cn + S.m1[0::2, n]
                sn = sn + S.m1[1::2, n]
            u = np.array([float(w[j, :nh] @ cn + w[j, nh:] @ sn) for j in range(J)])
            rc, rs = np.zeros((K, J, nh)), np.zeros((K, J, nh))
            for h in range(nh):
                ch[h][0].append(cn[h])
                ch[h][1].append(sn[h])
                for k in range(K):
                    for j in range(J):
                        if St.shat_fir:
                            rc[k, j, h] = float(sh[k, j] @ _hist(ch[h][0], M))
                            rs[k, j, h] = float(sh[k, j] @ _hist(ch[h][1], M))
                        else:
                            gk = n if g_ps else 0
                            gr, gi = Mo.g_re[k, j, h, gk], Mo.g_im[k, j, h, gk]
                            rc[k, j, h], rs[k, j, h] = gr * cn[h] - gi * sn[h], gi * cn[h] + gr * sn[h]
            if n >= St.n_on:
                g = St.mu / (St.eps + float(np.sum(rc ** 2 + rs ** 2))) if St.normalized else St.mu
                for j in range(J):
                    w[j, :nh] = St.leak[j] * w[j, :nh] - sum(g * e[k] * rc[k, j] for k in range(K))
                    w[j, nh:] = St.leak[j] * w[j, nh:] - sum(g * e[k] * rs[k, j] for k in range(K))
            else:
                u = np.zeros(J)
        if not np.all(np.abs(u) <= u_lim):
            return done(n, True)
        for j in range(J):
            cmd[j].append(u[j] + vn[j])
        lc[n // St.lc_block] += float(e @ e)
        if n % St.dec == 0:
            e_dec[n // St.dec], f_dec[n // St.dec], x_dec[n // St.dec] = e, f, xr
        if n >= St.n_tail:
            kt = n - St.n_tail
            tail_e[kt], tail_y[kt], tail_f[kt], tail_x[kt] = e, y, f, xr
        if nwh and n % St.w_dec == 0:
            w_hist[n // St.w_dec] = w
    return done(N, False)
