"""Metrics of a closed-loop run: line amplitudes, convergence from the line envelopes, the verdict.

Everything is judged on the PHYSICAL error (the measured error minus the drawn sensor noise): at the
controlled line the adaptive notch drives the measured error below the noise, so the physical
residual sits at the noise floor. Levels in dB re 1 (error unit), peak amplitudes.
"""
from __future__ import annotations

import math

import numpy as np

from avc.engine.noise import line_noise_powers, noise_modes
from avc.engine.result import ClosedLoopResult
from avc.errors import StabilityError
from avc.wording import level_change

CONV_TOL_DB = 1.0        # a converged line stays within this of its final level
FLOOR_MARGIN_DB = 10.0   # one DFT bin of noise exceeds its mean by 10 dB with probability e^-10
AT_FLOOR_DB = 3.0        # a final level within 3 dB of the expected noise level is "at the floor"
RESOLUTION_DB = 100.0    # noise-free: a line 100 dB below its uncontrolled level counts as settled
CONVERGENCE_RULE = (
    "per controlled line: the physical line amplitude over consecutive windows of whole base periods "
    f"(single-bin DFT of the decimated record); converged at the first window centre after which every window "
    f"stays within {CONV_TOL_DB:g} dB of the final level (power mean of the last 10 % of the windows, >= 3), or, "
    f"when the line is at the floor (its final level, or its residual over the steady tail, within "
    f"{AT_FLOOR_DB:g} dB of the predicted noise floor of that window, or below it; without noise: its final level "
    f"{RESOLUTION_DB:g} dB below the uncontrolled line), below the expected noise level of one window + "
    f"{FLOOR_MARGIN_DB:g} dB (resp. {RESOLUTION_DB:g} dB below the uncontrolled line); the settled stretch must "
    f"cover the final 20 % of the run, over which a line not at its floor may not drift (linear trend) by more "
    f"than {CONV_TOL_DB:g} dB; and only if the line attenuation exceeds {CONV_TOL_DB:g} dB and no actuator limit "
    "clamps in the final 10 % of the run; with several error sensors, a harmonic converges when it does at each")


def line_names(harmonics, base_hz: float) -> list:
    """How a verdict names the controlled lines: 'h2' when every line is a whole order of the base
    frequency (the mesh harmonics), else each by its frequency at the start, '525 Hz' (the lines of a
    generic plant)."""
    if all(float(h).is_integer() for h in harmonics):
        return [f"h{int(h)}" for h in harmonics]
    return [f"{float(h) * base_hz:.4g} Hz" for h in harmonics]


def sensor_names(plant, n_sensors: int) -> list:
    """The error outputs' names (the plant's own), for the verdict."""
    names = getattr(plant, "output_names", None)
    outs = getattr(plant, "error_outputs", ())
    if names is None or len(outs) != n_sensors:
        return [f"sensor {k}" for k in range(n_sensors)]
    return [str(names[o]) if isinstance(o, (int, np.integer)) else str(o) for o in outs]


def tail_window(n_tail_avail: int, fs_hz: float, base_hz: float) -> int:
    """Length (samples) <= n_tail_avail closest to an integer number of base periods."""
    per = fs_hz / base_hz
    kmax = int(n_tail_avail // per)
    if kmax < 1:
        return n_tail_avail
    best, best_err = int(round(kmax * per)), 1e9
    for k in range(kmax, max(kmax - 50, 0), -1):
        nw = int(round(k * per))
        if nw > n_tail_avail:
            continue
        err = abs(nw - k * per)
        if err < best_err - 1e-12:
            best, best_err = nw, err
        if err < 1e-9:
            break
    return best


def line_amplitudes(x: np.ndarray, phase: np.ndarray, harmonics) -> np.ndarray:
    """Complex amplitude X_h = (2/N) sum x(n) e^{-j h phi(n)} (x ~ Re(X_h e^{j h phi})); x (N,) or (N, C)
    gives (H,) or (H, C)."""
    h = np.asarray(harmonics, dtype=float)[:, None]
    return 2.0 / x.shape[0] * (np.exp(-1j * h * phase[None, :]) @ x)


def db(a):
    return 20.0 * np.log10(np.maximum(np.abs(a), 1e-300))


def period_windows(phase: np.ndarray, periods: int) -> tuple:
    """(start, stop) sample indices of consecutive windows of ``periods`` whole base periods: window m holds
    the samples whose phase lies in [2 pi periods m, 2 pi periods (m + 1)) from the first sample's (empty
    windows dropped; none when the record is shorter than one)."""
    phase = np.asarray(phase, dtype=float)
    cyc = (phase - phase[0]) / (2 * np.pi * int(periods))
    n_win = int(np.floor(cyc[-1] + 1e-12)) if len(cyc) else 0
    if n_win < 1:
        return np.zeros(0, int), np.zeros(0, int)
    b = np.searchsorted(cyc, np.arange(n_win + 1) - 1e-9)
    b[-1] = min(b[-1], len(phase))
    start, stop = b[:-1], b[1:]
    keep = stop > start
    return start[keep], stop[keep]


def line_envelope(x: np.ndarray, phase: np.ndarray, harmonics, periods: int):
    """Complex line amplitudes of ``x`` over consecutive windows of ``periods`` whole base periods.

    Window m holds the samples whose phase lies in [2 pi periods m, 2 pi periods (m + 1)) from the
    first sample (a run-up's windows shrink with its period). Returns (start, stop) sample indices
    and X (H, windows), X_h = (2/n) sum x e^{-j h phase} over the window."""
    x = np.asarray(x, dtype=float)
    phase = np.asarray(phase, dtype=float)
    start, stop = period_windows(phase, periods)
    if not len(start):
        return start, stop, np.zeros((len(harmonics), 0), complex)
    h = np.asarray(harmonics, dtype=float)[:, None]
    z = x[None, :] * np.exp(-1j * h * phase[None, :])
    X = np.add.reduceat(z, start, axis=1)
    X[:, -1] = z[:, start[-1]:stop[-1]].sum(axis=1)   # reduceat sums to the next start
    return start, stop, 2.0 * X / (stop - start)[None, :]


def line_convergence(t_c, lvl_db, floor_db, unc_db, att_db, t_on: float, clamped_at_end: list,
                     tol_db: float = CONV_TOL_DB, final_frac: float = 0.1, settle_db=None, at_floor=None):
    """Per line: (converged_s or None, None or the reason), by :data:`CONVERGENCE_RULE`.

    t_c (W,) window centres [s]; lvl_db (H, W) line level per window; floor_db (H,) the at-floor test
    of the final level; settle_db (H,) the level below which a window then counts as settled; unc_db,
    att_db (H,); at_floor (H,) True marks a line at the floor whatever its final envelope level."""
    settle_db = floor_db if settle_db is None else settle_db
    t_c = np.asarray(t_c, dtype=float)
    lvl_db = np.atleast_2d(np.asarray(lvl_db, dtype=float))
    W = lvl_db.shape[1]
    out = []
    n_f = max(int(round(final_frac * W)), 3)
    for h in range(lvl_db.shape[0]):
        if clamped_at_end:
            out.append((None, f"held by the {' and '.join(clamped_at_end)} limit (it still clamps at the end)"))
            continue
        if att_db[h] < -tol_db:
            out.append((None, f"amplified: the line is louder by {-att_db[h]:.1f} dB than without control"))
            continue
        if not att_db[h] > tol_db:
            out.append((None, f"unchanged: the line's level moved by {att_db[h]:+.1f} dB, within +-{tol_db:g} dB"))
            continue
        if W < 2 * n_f + 2:
            out.append((None, f"run too short for the envelope ({W} windows)"))
            continue
        lv = lvl_db[h]
        final = 10 * np.log10(np.mean(10 ** (lv[-n_f:] / 10)))
        on_floor = bool(final <= floor_db[h] or (at_floor is not None and at_floor[h]))
        settled = np.abs(lv - final) <= tol_db
        if on_floor:
            settled |= lv <= settle_db[h]
        bad = np.flatnonzero(~settled)
        first = 0 if len(bad) == 0 else int(bad[-1]) + 1
        drift = 0.0
        if not on_floor:   # a slow drift fits inside +-tol: the trend over the last 20 % must stay within tol too
            tt = t_c[-2 * n_f:]
            drift = abs(np.polyfit(tt - tt[0], lv[-2 * n_f:], 1)[0]) * (tt[-1] - tt[0])
        if first > W - 2 * n_f or drift > tol_db:
            out.append((None, f"still moving at the end (line level {final:.1f} dB; not within {tol_db:g} dB of it "
                              f"over the final 20 % of the run, or drifting {drift:.1f} dB over it)"))
            continue
        out.append((float(max(t_c[first] - t_on, 0.0)), None))
    return out


def clamps_in(tail_f, tail_x, d_next, arrays, f_sat, kp, s_lo, s_hi, n_from: int) -> list:
    """Which limits clamp at any sample from ``n_from`` of the tail (force, voltage), for any actuator,
    reconstructed from the recorded forces and displacements (the kernel's clamp conditions, to 1e-9)."""
    out = []
    f = np.asarray(tail_f[n_from:])
    if len(f) == 0:
        return out
    J = f.shape[1]
    if any(math.isfinite(f_sat[j]) and np.any(np.abs(f[:, j]) >= f_sat[j] * (1 - 1e-9)) for j in range(J)):
        out.append("force")
    hit_any = False
    for j in range(J):
        if not kp[j] > 0:
            continue
        x = np.asarray(tail_x[n_from:, j])
        # window on x_r(n) (start of the hold) and on the block part of x_r(n+1) (end of the hold)
        x_next = np.empty_like(x)
        feed = (d_next[n_from + 1:n_from + len(x)] @ arrays.dxd[j]) if arrays.dxd.shape[1] else 0.0
        x_next[:-1] = x[1:] - feed - f[1:] @ arrays.dxu[j]
        x_next[-1] = x[-1]
        span = kp[j] * max(abs(s_lo[j]), abs(s_hi[j]))
        for xx in (x, x_next):
            g = f[:, j] + kp[j] * xx
            if np.any((g >= kp[j] * s_hi[j] - 1e-9 * span) | (g <= kp[j] * s_lo[j] + 1e-9 * span)):
                hit_any = True
    if hit_any:
        out.append("voltage")
    return out


def _floors(arrays, drive, config, harm, base, mu, delay, g_est, weights, m1_rms, m2_rms, tail_y, tail_phase,
            n_w_dec, dec, n_tw):
    """Expected noise power of one envelope window's bin (floor_p) and of the tail window's (tail_p) of
    each line of sensor 0 [(error unit)^2], and whether it is the exact figure (exact_w): the exact loop
    theory for a constant-speed narrowband run with an exact model and one channel, else the white bound
    (the sensor noise's bin, |T| <= 1 at the line, plus with reference noise all the off-line power of the
    physical tail, S w m1 being broadband). An envelope window spans n_w_dec samples of the record
    decimated by ``dec``: the loop's noise at the line is narrowband (the notch's bandwidth), so its bin is
    that of the full-rate record of that span; white noise in the decimated record has the bin power
    4 sigma^2 / n_w_dec. One eigen-decomposition per noise input serves all the lines."""
    nh = len(harm)
    floor_p, tail_p, exact_w = np.zeros(nh), np.zeros(nh), np.zeros(nh, bool)
    if not (m2_rms > 0 or m1_rms > 0):
        return floor_p, tail_p, exact_w
    exact = (config.form == "narrowband" and drive.constant_speed and config.model.kind in ("exact", "perturbed")
             and arrays.bu.shape[0] == 1 and arrays.ce.shape[0] == 1)
    if exact and config.normalized:
        # on tones the normaliser eps + sum_h |Shat_h|^2 is a constant: the loop is the plain one at
        # mu / that; reference noise makes it vary, and then the LTI theory does not hold
        exact = not m1_rms > 0
        mu = mu / (config.eps + float(np.sum(np.abs(np.asarray(g_est)[0, 0]) ** 2)))
    om = 2 * np.pi * harm * base / drive.fs_hz
    n_w = int(round(n_w_dec * dec))
    modes = {}

    def mode(inject):      # the eigen-decomposition of this noise input, once for all the lines
        if inject not in modes:
            modes[inject] = noise_modes(arrays, om, g_est[0, 0], mu, delay, inject)
        return modes[inject]
    for h in range(nh):
        p = None
        if exact:
            try:
                p = np.zeros(2)
                if m2_rms > 0:
                    p += m2_rms ** 2 * np.array(line_noise_powers(arrays, om, g_est[0, 0], mu, delay, (n_w, n_tw),
                                                                  "sensor", h, modes=mode("sensor")))
                if m1_rms > 0:
                    p += (m1_rms ** 2 * float(np.sum(np.asarray(weights) ** 2))
                          * np.array(line_noise_powers(arrays, om, g_est[0, 0], mu, delay, (n_w, n_tw), "command", h,
                                                       modes=mode("command"))))
                p = [float(p[0]), float(p[1])]
                if not min(p) > 0:
                    p = None
                else:
                    exact_w[h] = True
            except StabilityError:
                p = None
        if p is None:
            pw = m2_rms ** 2
            if m1_rms > 0:
                lines = drive.line_amplitude.keys() if drive.line_amplitude else harm
                yt = tail_y - sum((line_amplitudes(tail_y, tail_phase, [k])[0] * np.exp(1j * k * tail_phase)).real
                                  for k in lines)
                pw += float(np.mean(yt ** 2))
            p = [4.0 * pw / n_w_dec, 4.0 * pw / n_tw]
        floor_p[h], tail_p[h] = p
    return floor_p, tail_p, exact_w


def assemble(*, plant, arrays, drive, config, records, reference, mu, bound, n_on, n_tail, tail_n, dec, nb, delay,
             f_sat, windows, kp, s_lo, s_hi, m1_rms, m2_rms, m2, g_est, tracking, betas) -> ClosedLoopResult:
    """The frozen result of a run from the kernel's :class:`~avc.engine.records.LoopRecords` (``records``) and
    those of the open-loop pass (``reference``)."""
    r = records
    lc, e_dec, f_dec, x_dec = r.block_error_energy, r.error, r.force, r.actuator_displacement
    tail_e, tail_f, tail_x, tail_y = r.tail_error, r.tail_force, r.tail_displacement, r.tail_physical_error
    w, sh, n_done, diverged, n_sat = r.weights, r.path_models, r.n_done, r.diverged, r.n_saturated
    w_hist = r.weight_history
    diverged = bool(diverged)
    fs = drive.fs_hz
    N = drive.n_samples
    J, K = arrays.bu.shape[0], arrays.ce.shape[0]
    harm = np.asarray(config.harmonics, dtype=float)
    nh = len(harm)
    base = float(drive.base_hz[-1])
    phase = drive.phase_rad
    tail_d = reference.tail_physical_error
    t_on = n_on / fs
    n_lc = max(n_done // nb, 1)
    lc_t = (np.arange(n_lc) + 0.5) * nb / fs
    # learning-curve plotting floor: 100 dB below the uncontrolled mean square
    floor = max(float(np.mean(tail_d ** 2)) * K, 1e-300) * 1e-10
    lc_db = 10 * np.log10(np.maximum(lc[:n_lc] / nb, floor))
    n_dec = max((n_done - 1) // dec + 1, 1) if n_done > 0 else 0
    nw = tail_window(tail_n, fs, base)
    ph_t = phase[N - nw:]
    unc = line_amplitudes(tail_d[tail_n - nw:], ph_t, harm)                 # (H, K)
    rms_unc = float(np.sqrt(np.mean(tail_d[:, 0] ** 2)))
    fa = np.zeros((nh, J), complex)
    xa = np.zeros((nh, J), complex)
    if diverged:
        good = max(n_done - n_tail, 0)
        if good > 0:
            res_amp = line_amplitudes(tail_y[:good], phase[n_tail:n_tail + good], harm)
            rms_res = float(np.sqrt(np.mean(tail_y[:good, 0] ** 2)))
        else:
            seg = e_dec[:n_dec, 0]
            rms_res = float(np.sqrt(np.mean(seg ** 2))) if n_dec else rms_unc
            res_amp = np.abs(unc) * rms_res / max(rms_unc, 1e-300)
        stroke = np.max(np.abs(x_dec[:n_dec]), axis=0) if n_dec else np.zeros(J)
        f_peak = np.max(np.abs(f_dec[:n_dec]), axis=0) if n_dec else np.zeros(J)
    else:
        res_amp = line_amplitudes(tail_y[tail_n - nw:], ph_t, harm)
        rms_res = float(np.sqrt(np.mean(tail_y[:, 0] ** 2)))
        fa = line_amplitudes(tail_f[tail_n - nw:], ph_t, harm)
        xa = line_amplitudes(tail_x[tail_n - nw:], ph_t, harm)
        tt = np.arange(len(tail_x))
        stroke = np.zeros(J)
        for j in range(J):
            xd = tail_x[:, j] - np.polyval(np.polyfit(tt, tail_x[:, j], 1), tt) if len(tail_x) > 2 else tail_x[:, j]
            stroke[j] = float(np.max(np.abs(xd))) if len(xd) else 0.0
        f_peak = np.max(np.abs(tail_f), axis=0) if len(tail_f) else np.zeros(J)
    unc_db, res_db = db(unc), db(res_amp)                                    # (H, K)
    att_db = unc_db - res_db
    saturation = [nm for nm, c in (("force", n_sat[0]), ("voltage", n_sat[1])) if c > 0]
    saturated = bool(any(math.isfinite(f_sat[j]) and f_peak[j] >= f_sat[j] * (1 - 1e-12) for j in range(J))
                     or n_sat[0] > 0 or n_sat[1] > 0)
    # ---- convergence from the line envelopes (every sensor), the floors of sensor 0
    m2_0 = float(m2_rms[0]) if len(m2_rms) else 0.0
    floor_label = "sensor noise" if np.any(m2_rms > 0) else "numerical (no sensor noise)"
    if m1_rms > 0:
        floor_label = "sensor and reference noise" if np.any(m2_rms > 0) else "reference noise"
    line_t, line_lvl = np.zeros(0), np.zeros((nh, 0))
    conv_h, why_h, clamped = [None] * nh, ["diverged"] * nh, []
    floor_db_l, resid_floor_db = [], []
    if not diverged:
        idx = np.arange(n_dec) * dec
        y_dec = np.asarray(e_dec[:n_dec], dtype=float) - (m2[idx] if len(m2) else 0.0)
        T_w = min(max((N / fs) / 200.0, 2e-3), 20e-3)
        periods = max(int(round(T_w * base)), 1, int(math.ceil(8 * dec * base / fs)))
        n_tw = tail_window(len(tail_y), fs, base)
        final_n = max(int(round(0.1 * N)), 1)
        n_from = max(len(tail_f) - final_n, 0)
        d_next = drive.d[n_tail:] if n_tail < N else np.zeros((len(tail_f), drive.d.shape[1]))
        clamped = clamps_in(tail_f, tail_x, d_next, arrays, f_sat, kp, s_lo, s_hi, n_from)
        conv_all = []
        for k in range(K):
            start, stop, X = line_envelope(y_dec[:, k], phase[idx], harm, periods)
            lvl = db(X)
            t_c = (start + stop - 1) / 2.0 * dec / fs
            n_w = float(np.mean(stop - start)) if len(start) else 1.0
            if k == 0:
                floor_p, tail_p, exact_w = _floors(arrays, drive, config, harm, base, mu, delay, g_est, w, m1_rms,
                                                   m2_0, tail_y[:, 0], phase[n_tail:], n_w, dec, n_tw)
            else:   # the white bound (the sensor noise's bin) for the other sensors
                floor_p = np.full(nh, 4.0 * float(m2_rms[k]) ** 2 / n_w)
                tail_p = np.full(nh, 4.0 * float(m2_rms[k]) ** 2 / n_tw)
                exact_w = np.zeros(nh, bool)
            fdb = 10 * np.log10(np.maximum(floor_p, 1e-300))
            # an upper-bound window floor may not declare a line at the floor (a slow loop's noise is far below)
            at_floor = np.maximum(np.where(exact_w, fdb + AT_FLOOR_DB, -np.inf), unc_db[:, k] - RESOLUTION_DB)
            settle = np.maximum(fdb + FLOOR_MARGIN_DB, unc_db[:, k] - RESOLUTION_DB)
            rfl = [10 * math.log10(p) if p > 0 else None for p in tail_p]
            flag = [None if fl is None else bool(r_ <= fl + AT_FLOOR_DB) for r_, fl in zip(res_db[:, k], rfl)]
            conv_all.append(line_convergence(t_c, lvl, at_floor, unc_db[:, k], att_db[:, k], t_on, clamped,
                                             settle_db=settle, at_floor=flag))
            if k == 0:
                line_t, line_lvl = t_c, lvl
                floor_db_l = [float(d) if p > 0 else None for d, p in zip(fdb, floor_p)]
                resid_floor_db = rfl
        conv_h, why_h = [], []
        for h in range(nh):   # a harmonic converges when it does at every sensor
            cs = [conv_all[k][h][0] for k in range(K)]
            ws = [conv_all[k][h][1] for k in range(K)]
            conv_h.append(max(cs) if all(c is not None for c in cs) else None)
            why_h.append(None if conv_h[-1] is not None else
                         "; ".join((f"{sensor_names(plant, K)[k]}: {wk}" if K > 1 else wk)
                                   for k, wk in enumerate(ws) if wk))
    converged = max(conv_h) if (not diverged and all(c is not None for c in conv_h)) else None
    hk = [int(h) if float(h).is_integer() else float(h) for h in harm]
    names = line_names(harm, base)
    if diverged:
        verdict = (f"diverged at t = {n_done / fs:.4f} s (the error or the command left the guard band); "
                   "no residual or attenuation figure")
    elif converged is not None:
        each = ", ".join(f"{nm} {c:.4f} s" for nm, c in zip(names, conv_h)) if nh > 1 else ""
        verdict = (f"converged in {converged:.4f} s" + (f" ({each})" if each else "")
                   + f" (line within {CONV_TOL_DB:g} dB of its final level or at the {floor_label} floor)")
    else:
        why = "; ".join(f"{nm}: {w_}" if nh > 1 else w_ for nm, w_ in zip(names, why_h) if w_)
        verdict = f"not converged: {why}"
    if saturation:
        lim = []
        if n_sat[0] > 0:
            lim.append(f"force limit {float(np.min(f_sat)):.4g} N (or N m) bit at {int(n_sat[0])} samples")
        if n_sat[1] > 0:
            ws_ = [w_ for w_ in windows if w_ is not None]
            lim.append(f"stack-voltage window [{ws_[0][0]:.4g}, {ws_[0][1]:.4g}] V bit at {int(n_sat[1])} samples")
        verdict = f"{verdict}; saturated: " + ", ".join(lim)
    if K > 1 and not diverged:          # every error sensor's lines, not only the first's
        per = "; ".join(f"{nm}: " + ", ".join(level_change(a) for a in att_db[:, k])
                        for k, nm in enumerate(sensor_names(plant, K)))
        verdict = f"{verdict}; per error sensor (each line against no control): {per}"
    res_list = [None] * nh if diverged else res_db[:, 0].tolist()
    att_list = [None] * nh if diverged else att_db[:, 0].tolist()
    sensors = [{"uncontrolled_db": unc_db[:, k].tolist(),
                "residual_db": [None] * nh if diverged else res_db[:, k].tolist(),
                "attenuation_db": [None] * nh if diverged else att_db[:, k].tolist()} for k in range(K)]
    actuators = [{"force_amp_n": np.abs(fa[:, j]).tolist(), "force_phase_rad": np.angle(fa[:, j]).tolist(),
                  "xr_amp_m": np.abs(xa[:, j]).tolist(), "xr_phase_rad": np.angle(xa[:, j]).tolist(),
                  "force_peak_n": float(f_peak[j]), "stroke_m": float(stroke[j])} for j in range(J)]
    # the uncontrolled run with the same sensor noise (same draw): like-with-like spectra and learning curves
    m2_tail = m2[n_tail:] if len(m2) else 0.0
    d_dec = np.asarray(reference.error[:(N - 1) // dec + 1], dtype=float)
    i_dec = np.arange(len(d_dec)) * dec
    meas0 = d_dec + (m2[i_dec] if len(m2) else 0.0)
    blk = i_dec // nb
    sel = blk < n_lc
    cnt = np.bincount(blk[sel], minlength=n_lc)
    ms0 = np.bincount(blk[sel], weights=np.sum(meas0[sel] ** 2, axis=1), minlength=n_lc) / np.maximum(cnt, 1)
    return ClosedLoopResult(
        fs_hz=fs, delay_samples=int(delay), duration_s=N / fs, mesh_hz=base, harmonics=tuple(hk),
        form=config.form, model=config.model.kind, mu=float(mu), mu_max=None if bound is None else bound.mu_max,
        diverged=diverged, diverged_at_s=(n_done / fs) if diverged else None, verdict=verdict,
        uncontrolled_db=unc_db[:, 0].tolist(), residual_db=res_list, attenuation_db=att_list,
        residual_before_stop_db=res_db[:, 0].tolist() if diverged else None,
        rms_uncontrolled_m_s2=rms_unc, rms_residual_m_s2=rms_res, converged_s=converged,
        force_amp_n=np.abs(fa[:, 0]).tolist(), force_phase_rad=np.angle(fa[:, 0]).tolist(),
        force_peak_n=float(f_peak[0]), stroke_m=float(stroke[0]), stroke_amp_m=np.abs(xa[:, 0]).tolist(),
        xr_amp_m=np.abs(xa[:, 0]).tolist(), xr_phase_rad=np.angle(xa[:, 0]).tolist(), saturated=saturated,
        control_on_s=t_on, n_actuators=J, n_sensors=K, sensors=sensors, actuators=actuators,
        leaks=[float(b) for b in betas], force_clamped_samples=int(n_sat[0]),
        voltage_clamped_samples=int(n_sat[1]), saturation=saturation, model_tracking=tracking,
        mesh_hz_start=float(drive.base_hz[0]), converged_s_per_harmonic=conv_h, convergence_rule=CONVERGENCE_RULE,
        not_converged_why=why_h, saturated_at_end=clamped, line_floor_db=floor_db_l, residual_floor=floor_label,
        residual_floor_db=resid_floor_db, bound_rule="" if bound is None else bound.rule,
        model_eigs=[] if bound is None else [[complex(x) for x in e] for e in bound.model_eigs],
        t_dec_s=np.arange(n_dec) * dec / fs, e_dec=e_dec[:n_dec], f_dec=f_dec[:n_dec], x_dec=x_dec[:n_dec],
        lc_t_s=lc_t, lc_db=lc_db, tail_t_s=(n_tail + np.arange(tail_n)) / fs, tail_e=tail_y, tail_f=tail_f,
        tail_x=tail_x, tail_phase_rad=phase[n_tail:], tail_e_uncontrolled=tail_d, tail_e_measured=tail_e,
        tail_e_uncontrolled_measured=np.asarray(tail_d) + m2_tail, lc_db_uncontrolled=10 * np.log10(
            np.maximum(ms0, 1e-300)), line_t_s=line_t, line_db=line_lvl, weights=np.asarray(w),
        weight_history=np.asarray(w_hist), shat=np.asarray(sh))
