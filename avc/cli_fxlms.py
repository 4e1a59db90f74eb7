"""``avc fxlms`` (one closed-loop run on a concept's rotor plant) and ``avc noise`` (SNR sweep).

Public API for other commands (compare, sweep, bench): :func:`fxlms_case` returns the JSON-ready
dict of one run, :func:`noise_sweep` the sweep. Units: SI inside; Hz, dB at the edge; torque
concepts report the equivalent force T/R_g.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from avc.cli import add_scenario_args
from avc.errors import InputError
from avc.io import atomic_savefig, atomic_savez, atomic_write_json, to_jsonable

CONCEPTS = ("c1_torque", "c1_force", "c2", "c3", "c4")
TORQUE = ("c1_torque", "c2")
STACK = ("c3", "c4")
MODEL_KINDS = ("exact", "identified", "online")
DEFAULT_SNR_ERR_DB = 40.0     # error-sensor SNR of a default `avc fxlms` run, the same as `avc compare`


def _float_arg(text):
    try:
        return float(text)
    except ValueError:
        raise InputError(f"expected a number, got {text!r}") from None


def register(sub) -> None:
    p = sub.add_parser("fxlms", help="FxLMS closed loop on a concept's rotor plant (time domain, numba)",
                       description="Sample-by-sample FxLMS on the discrete modal rotor plant. The actuator "
                                   "command is zero-order held (a DAC); the transmission error enters as the "
                                   "exact continuous tones it is (during a run-up, --mesh-hz-end, at the "
                                   "instantaneous frequency). Housing acceleration is the error; one "
                                   "sample of computational delay. Prints attenuation per harmonic, force, "
                                   "piezo drive (c3, c4), and which actuator limit bit, if any.")
    add_scenario_args(p)
    _common(p)
    p.add_argument("--mesh-hz-end", type=_float_arg, default=None,
                   help="run-up: mesh frequency [Hz] at the end of the run, a linear ramp from --mesh-hz "
                        "(the tachometer phase follows; the exact narrowband model tracks the instantaneous "
                        "frequency). Default: none (constant speed)")
    p.add_argument("--form", default="narrowband", help="controller form: fir or narrowband (default narrowband)")
    p.add_argument("--taps", type=int, default=32, help="FIR taps L, >= 1 (default 32; fir form only)")
    p.add_argument("--mu", type=_float_arg, default=None,
                   help="step size, > 0 [N^2 s^4/m^2 for the plain form (weights in N, error and filtered "
                        "reference in m/s^2 and m/s^2 per N; N m for torque concepts); dimensionless mu_bar "
                        "with --normalized] (default: 0.3 x the computed stability bound)")
    p.add_argument("--normalized", action="store_true",
                   help="normalised step mu/(eps + |r_hat|^2) (default off)")
    p.add_argument("--leak", type=_float_arg, default=0.0, help="leakage beta >= 0 [1/mu units: the weights shrink by (1 - mu beta) "
                                                                          "per sample] (default 0)")
    p.add_argument("--model", default="exact",
                   help="secondary-path model: exact, identified or online (default exact)")
    p.add_argument("--model-phase-error-deg", type=_float_arg, default=0.0,
                   help="phase error added to the exact model [deg] (default 0)")
    p.add_argument("--no-stability-check", action="store_true",
                   help="run a --mu above the computed bound (or a model with |phase error| >= 90 deg) "
                        "instead of refusing it (default off: refuse with exit 2)")
    p.add_argument("--snr-ref-db", type=_float_arg, default=math.inf,
                   help="reference SNR [dB]: tonal reference power / white noise power (default inf = none)")
    p.add_argument("--snr-err-db", type=_float_arg, default=DEFAULT_SNR_ERR_DB,
                   help="error-sensor SNR [dB]: uncontrolled disturbance power / white noise power (default "
                        f"{DEFAULT_SNR_ERR_DB:g}, as avc compare; inf = no sensor noise, the residual is then the "
                        "numerical floor)")
    p.add_argument("--force-limit-n", type=_float_arg, default=math.inf,
                   help="actuator saturation: |F_r| <= limit [N; for c1_torque and c2 the limit is on the "
                        "torque, in N m] (default inf = ideal actuator)")
    p.add_argument("--voltage-limit", type=_float_arg, default=None,
                   help="stack concepts c3, c4: the largest dynamic stack voltage |V| [V] about the bias. "
                        "V = (F_r + K_p x_r)/(K_p d33) (x_r the total actuator displacement) is clamped to "
                        "[-limit, +limit] at every sample, i.e. a 0..2*limit drive about a bias of limit; the "
                        "PSt1000 stack's 0-1000 V range is --voltage-limit 500. Default: none (the swing is "
                        "only checked afterwards against +-v_max/2 of the scenario, 500 V)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write fxlms.json, fxlms.npz and PNG plots into DIR (atomically; default: none)")
    p.set_defaults(func=cmd_fxlms)

    p = sub.add_parser("noise", help="SNR sweep of the FxLMS loop: simulated residual vs Eq. 21",
                       description="Reference-noise and sensor-noise sweeps on a concept's plant; the simulated "
                                   "line residual beside the Eq. 21 (coherence) prediction.")
    add_scenario_args(p)
    _common(p)
    p.add_argument("--form", default="narrowband", help="controller form: fir or narrowband (default narrowband)")
    p.add_argument("--taps", type=int, default=32, help="FIR taps L, >= 1 (default 32; fir form only)")
    p.add_argument("--snrs-db", default="0,10,20,30,40", help="comma-separated SNRs [dB] (default 0,10,20,30,40)")
    p.add_argument("--seeds", type=int, default=8,
                   help="noise realisations averaged per SNR (line power mean), >= 1 (default 4)")
    p.add_argument("--out", metavar="DIR", default=None, help="write noise.json and noise.png into DIR (default: none)")
    p.set_defaults(func=cmd_noise)


def _common(p):
    p.add_argument("--concept", required=True, help=f"actuation concept, one of {', '.join(CONCEPTS)} (required)")
    p.add_argument("--mesh-hz", type=_float_arg, default=300.0, help="mesh frequency [Hz] (default 300)")
    p.add_argument("--harmonics", type=int, default=1, help="control mesh harmonics 1..N (default 1)")
    p.add_argument("--duration-s", type=_float_arg, default=2.0, help="simulated time [s] (default 2)")
    p.add_argument("--seed", type=int, default=0, help="noise seed, an integer (default 0)")
    p.add_argument("--variant", default=None,
                   help="actuation variant: single or reaction (default: the scenario's, else single)")
    p.add_argument("--json", action="store_true", help="print the JSON result on stdout (default: a summary)")


def _setup(scn, concept, mesh_hz, duration_s, variant, mesh_hz_end=None):
    from plant.discrete import discretize
    from plant.excitation import mesh_excitation
    from plant.rotor import modal_plant

    if concept not in CONCEPTS:
        raise InputError(f"--concept must be one of {', '.join(CONCEPTS)}, got {concept!r}")
    if not (math.isfinite(mesh_hz) and mesh_hz > 0):
        raise InputError(f"--mesh-hz must be > 0, got {mesh_hz}")
    fs = scn.time.fs_hz
    if mesh_hz >= fs / 2:
        raise InputError(f"--mesh-hz must be below fs/2 = {fs / 2:.0f} Hz, got {mesh_hz}")
    if mesh_hz_end is not None:
        if not (math.isfinite(mesh_hz_end) and 0 < mesh_hz_end < fs / 2):
            raise InputError(f"--mesh-hz-end must be in (0, fs/2 = {fs / 2:.0f}) Hz, got {mesh_hz_end}")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"--duration-s must be > 0, got {duration_s}")
    variant = variant or getattr(scn.study, "variant", "single")
    try:
        plant = modal_plant(scn.rotor, concept, variant)
        cut = scn.time.truncate_above_hz
        dp = discretize(plant, fs, cutoff_hz=cut if cut > 0 else None)
        te = tuple(scn.time.te_harmonics_m)
        ph = tuple(np.deg2rad(scn.time.te_phases_deg)) if len(scn.time.te_phases_deg) == len(te) else None
        speed = mesh_hz if mesh_hz_end is None or mesh_hz_end == mesh_hz else (mesh_hz, mesh_hz_end)
        exc = mesh_excitation(fs, duration_s, mesh_hz=speed, teeth=scn.time.gear_teeth, te_amp_m=te,
                              te_phase_rad=ph)
    except ValueError as exc_:
        raise InputError(str(exc_)) from exc_
    return plant, dp, exc, variant


def fxlms_case(scn, concept: str, mesh_hz: float = 300.0, harmonics: int = 1, duration_s: float = 2.0,
               form: str = "narrowband", taps: int = 32, mu=None, normalized: bool = False, leak: float = 0.0,
               model: str = "exact", model_phase_error_deg: float = 0.0, snr_ref_db: float = math.inf,
               snr_err_db: float = math.inf, seed: int = 0, variant=None, keep_result: bool = False,
               force_limit_n: float = math.inf, voltage_limit_v: float | None = None,
               mesh_hz_end: float | None = None, check_stability: bool = True, track_model: bool = True):
    """One closed-loop run on the concept's rotor plant. Returns the JSON-ready dict (and the
    ``ClosedLoopResult`` too if ``keep_result``). Keys: concept, variant, mesh_hz, fs_hz, harmonics,
    form, model, delay_samples, mu, mu_max, attenuation_db, residual_db, uncontrolled_db (lists per
    harmonic, dB re 1 m/s^2 peak), force_n (steady amplitude per harmonic; torque as T/R_g),
    force_phase_deg, stroke_m, voltage_v, current_a, power_va, voltage_fd_v, td_vs_fd_db (null
    without a stack), converged_s (overall: the last line to converge; None if any line did not),
    converged_s_per_harmonic, not_converged_why (per harmonic), convergence_rule, saturated_at_end (limits
    still clamping in the final 10 %), residual_floor ("sensor noise", or "numerical (no sensor noise)" when
    snr_err_db is inf), residual_floor_db (the predicted noise floor of residual_db, per harmonic),
    diverged, diverged_at_s (a diverged run has null residual_db and attenuation_db;
    residual_before_stop_db holds the levels of the samples before the stop), verdict, within_limits, saturated,
    saturation (which limits bit), force_limit_n, voltage_limit_v, mesh_hz_end, model_tracking.

    ``force_limit_n`` [N, or N m for c1_torque/c2]: force clamp. ``voltage_limit_v`` [V] (c3, c4 only):
    the dynamic stack voltage clamped to +-voltage_limit_v every sample (a 0..2 limit range about a
    bias of limit; 500 V is the stack's 0-1000 V range).
    ``mesh_hz_end`` [Hz]: linear run-up from ``mesh_hz``; metrics at the end of the ramp."""
    from avc.closedloop import run_closed_loop
    from avc.piezo_time import piezo_from_result
    from controllers.fxlms import FxLMSConfig, SecondaryPathModel

    if model not in MODEL_KINDS:
        raise InputError(f"--model must be one of {', '.join(MODEL_KINDS)}, got {model!r}")
    if int(harmonics) < 1:
        raise InputError(f"--harmonics must be >= 1, got {harmonics}")
    if not (force_limit_n > 0):
        raise InputError(f"--force-limit-n must be > 0 [N, N m for torque concepts], got {force_limit_n}")
    if voltage_limit_v is not None:
        if concept not in STACK:
            raise InputError(f"--voltage-limit applies to the stack concepts {', '.join(STACK)}, not {concept}")
        if not (math.isfinite(voltage_limit_v) and voltage_limit_v > 0):
            raise InputError(f"--voltage-limit must be a positive finite voltage [V], got {voltage_limit_v}")
    plant, dp, exc, variant = _setup(scn, concept, mesh_hz, duration_s, variant, mesh_hz_end)
    kind = "perturbed" if model == "exact" and model_phase_error_deg != 0.0 else model
    cfg = FxLMSConfig(form=form, harmonics=tuple(range(1, int(harmonics) + 1)), taps=taps, mu=mu,
                      normalized=normalized, leak=leak,
                      model=SecondaryPathModel(kind=kind, phase_error_deg=model_phase_error_deg, seed=seed + 1))
    vw = None if voltage_limit_v is None else (-float(voltage_limit_v), float(voltage_limit_v))
    r = run_closed_loop(dp, exc, cfg, delay_samples=scn.time.delay_samples, snr_ref_db=snr_ref_db,
                        snr_err_db=snr_err_db, seed=seed, f_sat_n=force_limit_n, v_window_v=vw,
                        k_p_n_per_m=scn.piezo.stiffness_n_per_m, d33_m_per_v=scn.piezo.d33_m_per_v,
                        check_stability=check_stability, track_model=track_model)
    mesh_hz = r.mesh_hz
    scale = 1.0 / scn.rotor.gear_base_radius_m if concept in TORQUE else 1.0
    out = dict(concept=concept, variant=variant, mesh_hz=float(mesh_hz), fs_hz=dp.fs_hz,
               modes_kept=dp.n_modes, modes_dropped=dp.n_dropped,
               mesh_hz_start=r.mesh_hz_start, mesh_hz_end=None if exc.constant_speed else float(mesh_hz_end),
               model_tracking=r.model_tracking, force_limit_n=force_limit_n, voltage_limit_v=voltage_limit_v,
               saturation=r.saturation, force_clamped_samples=r.force_clamped_samples,
               voltage_clamped_samples=r.voltage_clamped_samples,
               harmonics=list(cfg.harmonics), form=form, model=kind, delay_samples=r.delay_samples,
               mu=r.mu, mu_max=r.mu_max, normalized=normalized, leak=leak,
               snr_ref_db=snr_ref_db, snr_err_db=snr_err_db, seed=seed,
               attenuation_db=r.attenuation_db, residual_db=r.residual_db, uncontrolled_db=r.uncontrolled_db,
               rms_uncontrolled_m_s2=r.rms_uncontrolled_m_s2, rms_residual_m_s2=r.rms_residual_m_s2,
               force_n=[f * scale for f in r.force_amp_n], force_phase_deg=np.rad2deg(r.force_phase_rad).tolist(),
               force_reported_as="torque / R_g" if concept in TORQUE else "force",
               force_peak_n=r.force_peak_n * scale, stroke_m=r.stroke_m,
               voltage_v=None, current_a=None, power_va=None, voltage_fd_v=None, td_vs_fd_db=None,
               converged_s=r.converged_s, converged_s_per_harmonic=r.converged_s_per_harmonic,
               not_converged_why=r.not_converged_why, convergence_rule=r.convergence_rule,
               saturated_at_end=r.saturated_at_end, residual_floor=r.residual_floor,
               residual_floor_db=r.residual_floor_db, residual_before_stop_db=r.residual_before_stop_db,
               diverged=r.diverged, diverged_at_s=r.diverged_at_s, verdict=r.verdict,
               saturated=r.saturated, within_limits=bool(not r.diverged and not r.saturated))
    if concept in STACK and not r.diverged:
        hrr = plant.receptance(np.array(cfg.harmonics) * mesh_hz)[:, 1, 1]
        pz_p = scn.piezo
        pz = piezo_from_result(r, hrr, k_p_n_per_m=pz_p.stiffness_n_per_m, d33_m_per_v=pz_p.d33_m_per_v,
                               c0_f=pz_p.capacitance_f, k2=pz_p.coupling_k2,
                               v_max_v=2 * voltage_limit_v if voltage_limit_v is not None else pz_p.v_max_v,
                               stroke_max_m=pz_p.stroke_m)
        out.update(voltage_v=pz.voltage_amp_v, current_a=pz.current_amp_a, power_va=pz.power_va,
                   voltage_fd_v=pz.voltage_fd_amp_v, td_vs_fd_db=pz.td_vs_fd_db, voltage_swing_v=pz.v_swing_v,
                   within_limits=bool(out["within_limits"] and pz.within_limits), piezo_verdict=pz.verdict)
    out = to_jsonable(out)
    return (out, r) if keep_result else out


def _write_out(outdir, js, r):
    """All of --out's files appear whole, or none of them (avc.io.atomic_dir)."""
    from avc.io import atomic_dir

    with atomic_dir(outdir) as stage:
        _write_files(stage, js, r)


def _write_files(d: Path, js, r):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    atomic_write_json(d / "fxlms.json", js)
    atomic_savez(d / "fxlms.npz", **r.histories())
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(r.lc_t_s, r.lc_db_uncontrolled, color="grey", label="uncontrolled (same sensor noise)")
    ax.plot(r.lc_t_s, r.lc_db, label="controlled")
    ax.set(xlabel="t [s]", ylabel="measured error, mean square [dB re 1 (m/s^2)^2]")
    ax.set_title(f"learning curve ({r.verdict[:80]})", fontsize=8)
    ax.legend(fontsize=8)
    ax.grid(True)
    atomic_savefig(fig, d / "learning_curve.png", dpi=110)
    plt.close(fig)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.plot(r.t_dec_s, r.e_dec)
    a1.set(ylabel="error [m/s^2]")
    a2.plot(r.t_dec_s, r.f_dec)
    a2.set(xlabel="t [s]", ylabel="actuator [N or N m]")
    for a in (a1, a2):
        a.grid(True)
    atomic_savefig(fig, d / "signals.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    n = min(len(r.tail_e), 4096)
    f, p0 = welch(r.tail_e_uncontrolled_measured, fs=r.fs_hz, nperseg=n)
    _, p1 = welch(r.tail_e_measured, fs=r.fs_hz, nperseg=n)
    ax.plot(f, 10 * np.log10(np.maximum(p0, 1e-300)), label="uncontrolled (same sensor noise)")
    ax.plot(f, 10 * np.log10(np.maximum(p1, 1e-300)), label="controlled")
    ax.set(xlabel="f [Hz]", ylabel="PSD [dB re 1 (m/s^2)^2/Hz]",
           title="measured housing acceleration (steady tail, " + r.residual_floor + " floor)")
    ax.legend()
    ax.grid(True)
    atomic_savefig(fig, d / "spectra.png", dpi=110)
    plt.close(fig)


def cmd_fxlms(args) -> int:
    from avc.scenario import load_scenario

    scn = load_scenario(args.scenario, args.overrides)
    if args.taps < 1:
        raise InputError(f"--taps must be >= 1, got {args.taps}")
    js, r = fxlms_case(scn, args.concept, args.mesh_hz, args.harmonics, args.duration_s, args.form, args.taps,
                       args.mu, args.normalized, args.leak, args.model, args.model_phase_error_deg,
                       args.snr_ref_db, args.snr_err_db, args.seed, args.variant, keep_result=True,
                       force_limit_n=args.force_limit_n, voltage_limit_v=args.voltage_limit,
                       mesh_hz_end=args.mesh_hz_end, check_stability=not args.no_stability_check)
    if args.out:
        _write_out(args.out, js, r)
    if args.json:
        print(json.dumps(js, indent=2, allow_nan=False))
    else:
        h = js["harmonics"]
        print(f"{js['concept']} ({js['variant']}), mesh {js['mesh_hz']:.1f} Hz, fs {js['fs_hz']:.0f} Hz, "
              f"{js['form']} FxLMS, model {js['model']}, delay {js['delay_samples']} sample(s), mu {js['mu']:.3g}"
              + (f" (bound {js['mu_max']:.3g})" if js["mu_max"] is not None else " (no stable bound)"))
        print(f"  {js['verdict']}")
        for i, k in enumerate(h):
            if js["diverged"]:
                print(f"  h{k}: uncontrolled {js['uncontrolled_db'][i]:7.1f} dB re 1 m/s^2; diverged at "
                      f"t = {js['diverged_at_s']:.4f} s: no residual or attenuation figure")
                continue
            fl = js["residual_floor_db"][i] if js["residual_floor_db"] else None
            floor = ("numerical floor: no sensor noise" if js["residual_floor"].startswith("numerical")
                     else f"{js['residual_floor']} floor predicted at {fl:.1f} dB" if fl is not None
                     else f"{js['residual_floor']}")
            line = (f"  h{k}: {js['uncontrolled_db'][i]:7.1f} -> {js['residual_db'][i]:7.1f} dB re 1 m/s^2 "
                    f"(attenuation {js['attenuation_db'][i]:.1f} dB, {floor}), force {js['force_n'][i]:.4g} N")
            if js["voltage_v"] is not None:
                line += (f", V {js['voltage_v'][i]:.4g} V (paper's x_r=H_rr F_r: {js['voltage_fd_v'][i]:.4g} V), "
                         f"I {js['current_a'][i]:.4g} A, {js['power_va'][i]:.4g} VA")
            print(line)
        why = [f"{k} limit bit" for k in js["saturation"]]
        if "piezo_verdict" in js:
            why.append(f"piezo: {js['piezo_verdict']}")
        print(f"  within limits: {js['within_limits']}" + (f" ({'; '.join(why)})" if why else ""))
    return 0


def noise_sweep(scn, concept: str, mesh_hz: float = 300.0, snrs_db=(0, 10, 20, 30, 40), duration_s: float = 2.0,
                form: str = "narrowband", taps: int = 32, seed: int = 0, variant=None, seeds: int = 8) -> dict:
    """Reference-noise and sensor-noise sweeps at the controlled line (harmonic 1), like with like.

    Per SNR the simulated residual is the single-bin DFT power of the PHYSICAL housing acceleration
    over the steady tail (N_w samples, whole mesh periods), averaged over ``seeds`` realisations
    (seed, seed+1, ...): one realisation of a DFT bin of noise is exponentially distributed (a 95 %
    interval of -16 dB .. +4.8 dB about its mean), and the same seed at every SNR reuses the same
    normalised draws, so a single-seed sweep shows one constant offset at every SNR (seed 0 at
    300 Hz on c4: its sensor-noise bin happens to lie 14.9 dB below its expected value; the old
    "constant 16.8 dB" was that, not a formula error). Beside it, all in dB re 1 m/s^2 (power of
    the peak amplitude):

    * ``eq21_db``: Eq. 20-21 with per-bin densities (the feedforward Wiener limit at the DFT's
      resolution). Sensor noise: S_m2 in the bin, 4 sigma_m2^2/N_w. Reference noise: a tone sits in
      one bin and white m1 spreads over fs/2, so the bin SNR is SNR_r N_w/2 and the residual is
      uncontrolled - 10 log10(1 + SNR_r N_w/2) (not 1 + SNR_r: that is the broadband coherence).
    * ``realised_noise_db`` (sensor rows): the same bin of the m2 actually drawn (mean over the
      seeds): the physical residual follows it, realisation by realisation.
    * ``loop_db``: the converged adaptive loop's own prediction (:func:`avc.closedloop.line_noise_power`,
      narrowband form only): the loop is a feedback notch with a bandwidth of its own. Sensor noise
      reaches the physical output as -T m2 (T = 1 at the line; exact). Reference noise passes the
      weights, u = w.(r + m1), reaches the error through S and is then suppressed by the loop's
      sensitivity at the line, which a feedforward Wiener filter does not have: so the simulation
      lies BELOW eq21_db by the loop's suppression (loop_db - eq21_db), and the m1 terms of the weight
      update (second order, the misadjustment) are neglected, so with a fast loop (large mu |S|^2) the
      simulated residual can sit above loop_db.
    """
    from avc.closedloop import _tail_window, line_amplitudes, line_noise_power, loop_plant, secondary_path

    if int(seeds) < 1:
        raise InputError(f"--seeds must be >= 1, got {seeds}")
    rows = []
    lp = dp = None
    for which in ("reference", "sensor"):
        for snr in snrs_db:
            kw = dict(snr_ref_db=snr) if which == "reference" else dict(snr_err_db=snr)
            pw, pn, div = [], [], False
            for k in range(int(seeds)):
                js, r = fxlms_case(scn, concept, mesh_hz, 1, duration_s, form, taps, seed=seed + k,
                                   variant=variant, keep_result=True, **kw)
                div = div or js["diverged"]
                nw = _tail_window(len(r.tail_e), r.fs_hz, mesh_hz)
                if not js["diverged"]:
                    pw.append(abs(line_amplitudes(r.tail_e[-nw:], r.tail_phase_rad[-nw:], [1])[0]) ** 2)
                    m2 = (r.tail_e_measured - r.tail_e)[-nw:]
                    pn.append(abs(line_amplitudes(m2, r.tail_phase_rad[-nw:], [1])[0]) ** 2)
            unc = js["uncontrolled_db"][0]
            sim = 10 * math.log10(max(np.mean(pw), 1e-300)) if pw else None
            snr_lin = 10 ** (snr / 10)
            if which == "reference":
                eq21 = unc - 10 * math.log10(1 + snr_lin * nw / 2)
            else:
                sigma2 = js["rms_uncontrolled_m_s2"] ** 2 / snr_lin
                eq21 = 10 * math.log10(4 * sigma2 / nw)
            loop = None
            if form == "narrowband" and not div:
                if lp is None:
                    _, dp, _, _ = _setup(scn, concept, mesh_hz, duration_s, variant)
                    lp = loop_plant(dp)
                om = np.array([2 * np.pi * mesh_hz / dp.fs_hz])
                s_ = secondary_path(dp, [mesh_hz], r.delay_samples)
                if which == "sensor":
                    var = js["rms_uncontrolled_m_s2"] ** 2 / snr_lin
                    loop = 10 * math.log10(var * line_noise_power(lp, om, s_, r.mu, r.delay_samples, nw, "sensor"))
                else:
                    var = 0.5 / snr_lin * float(np.sum(np.asarray(r.weights) ** 2))
                    loop = 10 * math.log10(var * line_noise_power(lp, om, s_, r.mu, r.delay_samples, nw, "command"))
            rows.append(dict(noise=which, snr_db=snr, seeds=int(seeds), tail_samples=nw, residual_db=sim,
                             eq21_db=eq21, loop_db=loop, uncontrolled_db=unc,
                             realised_noise_db=(10 * math.log10(max(np.mean(pn), 1e-300))
                                                if which == "sensor" and pn else None),
                             attenuation_db=None if sim is None else unc - sim,
                             difference_db=None if (sim is None or loop is None) else sim - loop,
                             below_eq21_db=None if sim is None else eq21 - sim, diverged=div))
    return to_jsonable(dict(concept=concept, mesh_hz=mesh_hz, form=form, seeds=int(seeds), rows=rows,
                            note="line residual = single-bin DFT power of the physical housing acceleration "
                                 "over the steady tail, mean over the seeds. eq21 = Eq. 21 with per-bin "
                                 "densities (sensor: 4 sigma^2/N_w; reference: unc - 10 log10(1 + SNR_r N_w/2)); "
                                 "loop = the converged feedback notch's prediction (exact for sensor noise; "
                                 "reference noise: fed through the weights and S, then suppressed by the loop's "
                                 "sensitivity, so below eq21; weight-update noise neglected). diff = "
                                 "simulated - loop."))


def cmd_noise(args) -> int:
    from avc.scenario import load_scenario

    scn = load_scenario(args.scenario, args.overrides)
    try:
        snrs = [float(s) for s in args.snrs_db.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--snrs-db must be comma-separated numbers, got {args.snrs_db!r}") from None
    js = noise_sweep(scn, args.concept, args.mesh_hz, snrs, args.duration_s, args.form, args.taps, args.seed,
                     args.variant, seeds=args.seeds)
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        d = Path(args.out)
        atomic_write_json(d / "noise.json", js)
        fig, ax = plt.subplots(figsize=(7, 4))
        for which, mk in (("reference", "o"), ("sensor", "s")):
            rr = [r for r in js["rows"] if r["noise"] == which]
            ax.plot([r["snr_db"] for r in rr], [r["residual_db"] for r in rr], mk + "-", label=f"{which}: simulated")
            ax.plot([r["snr_db"] for r in rr], [r["eq21_db"] for r in rr], mk + "--", label=f"{which}: Eq. 21 per bin")
            if all(r["loop_db"] is not None for r in rr):
                ax.plot([r["snr_db"] for r in rr], [r["loop_db"] for r in rr], mk + ":", label=f"{which}: loop")
        ax.set(xlabel="SNR [dB]", ylabel="line residual [dB re 1 m/s^2]")
        ax.legend()
        ax.grid(True)
        atomic_savefig(fig, d / "noise.png", dpi=110)
        plt.close(fig)
    if args.json:
        print(json.dumps(js, indent=2, allow_nan=False))
    else:
        print(f"{js['concept']}, mesh {js['mesh_hz']:.1f} Hz, {js['form']}, {js['seeds']} seed(s): {js['note']}")

        def _f(x):
            return "   n/a" if x is None else f"{x:7.1f}"
        for r in js["rows"]:
            print(f"  {r['noise']:9s} SNR {r['snr_db']:5.1f} dB: simulated {_f(r['residual_db'])} dB, "
                  f"Eq. 21 per bin {_f(r['eq21_db'])} dB, loop {_f(r['loop_db'])} dB "
                  f"(simulated - loop {_f(r['difference_db'])} dB)"
                  + (f", drawn m2 bin {_f(r['realised_noise_db'])} dB" if r["realised_noise_db"] is not None else "")
                  + (" DIVERGED" if r["diverged"] else ""))
    return 0
