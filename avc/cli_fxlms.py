"""``avc fxlms`` (one closed-loop run on a concept's rotor plant) and ``avc noise`` (SNR sweep).

Public API for other commands (compare, sweep, bench): :func:`fxlms_case` returns the JSON-ready
dict of one run, :func:`noise_sweep` the sweep. Units: SI inside; Hz, dB at the edge; torque
concepts report the equivalent force T/R_g.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from avc.cli import add_scenario_args
from avc.errors import InputError
from avc.io import atomic_savefig, atomic_savez, atomic_write_json, to_jsonable

CONCEPTS = ("c1_torque", "c1_force", "c2", "c3", "c4")
TORQUE = ("c1_torque", "c2")
STACK = ("c3", "c4")
MODEL_KINDS = ("exact", "identified", "online")


def _float_arg(text):
    try:
        return float(text)
    except ValueError:
        raise InputError(f"expected a number, got {text!r}") from None


def register(sub) -> None:
    p = sub.add_parser("fxlms", help="FxLMS closed loop on a concept's rotor plant (time domain, numba)",
                       description="Sample-by-sample FxLMS on the ZOH-discretised modal rotor plant: TE at the "
                                   "mesh frequency, housing acceleration as error, one sample of computational "
                                   "delay. Prints attenuation per harmonic, force, piezo drive (c3, c4).")
    add_scenario_args(p)
    _common(p)
    p.add_argument("--form", default="narrowband", help="fir or narrowband (default)")
    p.add_argument("--taps", type=int, default=32, help="FIR taps L (default 32)")
    p.add_argument("--mu", type=_float_arg, default=None, help="step size (default: 0.3 x the stability bound)")
    p.add_argument("--normalized", action="store_true", help="normalised step mu/(eps + |r_hat|^2)")
    p.add_argument("--leak", type=_float_arg, default=0.0, help="leakage beta >= 0 (default 0)")
    p.add_argument("--model", default="exact", help="secondary-path model: exact, identified or online")
    p.add_argument("--model-phase-error-deg", type=_float_arg, default=0.0, help="phase error of the model [deg]")
    p.add_argument("--snr-ref-db", type=_float_arg, default=math.inf, help="reference SNR [dB] (inf = none)")
    p.add_argument("--snr-err-db", type=_float_arg, default=math.inf, help="error-sensor SNR [dB] (inf = none)")
    p.add_argument("--out", metavar="DIR", default=None, help="write fxlms.json, fxlms.npz and PNG plots")
    p.set_defaults(func=cmd_fxlms)

    p = sub.add_parser("noise", help="SNR sweep of the FxLMS loop: simulated residual vs Eq. 21",
                       description="Reference-noise and sensor-noise sweeps on a concept's plant; the simulated "
                                   "line residual beside the Eq. 21 (coherence) prediction.")
    add_scenario_args(p)
    _common(p)
    p.add_argument("--form", default="narrowband", help="fir or narrowband (default)")
    p.add_argument("--taps", type=int, default=32, help="FIR taps L (default 32)")
    p.add_argument("--snrs-db", default="0,10,20,30,40", help="comma-separated SNRs [dB]")
    p.add_argument("--out", metavar="DIR", default=None, help="write noise.json and noise.png")
    p.set_defaults(func=cmd_noise)


def _common(p):
    p.add_argument("--concept", required=True, help=f"one of {', '.join(CONCEPTS)}")
    p.add_argument("--mesh-hz", type=_float_arg, default=300.0, help="mesh frequency [Hz] (default 300)")
    p.add_argument("--harmonics", type=int, default=1, help="control mesh harmonics 1..N (default 1)")
    p.add_argument("--duration-s", type=_float_arg, default=2.0, help="simulated time [s] (default 2)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--variant", default=None, help="single (default) or reaction")
    p.add_argument("--json", action="store_true", help="print the JSON result")


def _setup(scn, concept, mesh_hz, duration_s, variant):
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
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"--duration-s must be > 0, got {duration_s}")
    variant = variant or getattr(scn.study, "variant", "single")
    try:
        plant = modal_plant(scn.rotor, concept, variant)
        dp = discretize(plant, fs)
        te = tuple(scn.time.te_harmonics_m)
        ph = tuple(np.deg2rad(scn.time.te_phases_deg)) if len(scn.time.te_phases_deg) == len(te) else None
        exc = mesh_excitation(fs, duration_s, mesh_hz=mesh_hz, teeth=scn.time.gear_teeth, te_amp_m=te,
                              te_phase_rad=ph)
    except ValueError as exc_:
        raise InputError(str(exc_)) from exc_
    return plant, dp, exc, variant


def fxlms_case(scn, concept: str, mesh_hz: float = 300.0, harmonics: int = 1, duration_s: float = 2.0,
               form: str = "narrowband", taps: int = 32, mu=None, normalized: bool = False, leak: float = 0.0,
               model: str = "exact", model_phase_error_deg: float = 0.0, snr_ref_db: float = math.inf,
               snr_err_db: float = math.inf, seed: int = 0, variant=None, keep_result: bool = False):
    """One closed-loop run on the concept's rotor plant. Returns the JSON-ready dict (and the
    ``ClosedLoopResult`` too if ``keep_result``). Keys: concept, variant, mesh_hz, fs_hz, harmonics,
    form, model, delay_samples, mu, mu_max, attenuation_db, residual_db, uncontrolled_db (lists per
    harmonic, dB re 1 m/s^2 peak), force_n (steady amplitude per harmonic; torque as T/R_g),
    force_phase_deg, stroke_m, voltage_v, current_a, power_va, voltage_fd_v, td_vs_fd_db (null
    without a stack), converged_s, diverged, diverged_at_s, verdict, within_limits, saturated."""
    from avc.closedloop import run_closed_loop
    from avc.piezo_time import piezo_from_result
    from controllers.fxlms import FxLMSConfig, SecondaryPathModel

    if model not in MODEL_KINDS:
        raise InputError(f"--model must be one of {', '.join(MODEL_KINDS)}, got {model!r}")
    if int(harmonics) < 1:
        raise InputError(f"--harmonics must be >= 1, got {harmonics}")
    plant, dp, exc, variant = _setup(scn, concept, mesh_hz, duration_s, variant)
    kind = "perturbed" if model == "exact" and model_phase_error_deg != 0.0 else model
    cfg = FxLMSConfig(form=form, harmonics=tuple(range(1, int(harmonics) + 1)), taps=taps, mu=mu,
                      normalized=normalized, leak=leak,
                      model=SecondaryPathModel(kind=kind, phase_error_deg=model_phase_error_deg, seed=seed + 1))
    r = run_closed_loop(dp, exc, cfg, delay_samples=scn.time.delay_samples, snr_ref_db=snr_ref_db,
                        snr_err_db=snr_err_db, seed=seed)
    scale = 1.0 / scn.rotor.gear_base_radius_m if concept in TORQUE else 1.0
    out = dict(concept=concept, variant=variant, mesh_hz=float(mesh_hz), fs_hz=dp.fs_hz,
               harmonics=list(cfg.harmonics), form=form, model=kind, delay_samples=r.delay_samples,
               mu=r.mu, mu_max=r.mu_max, normalized=normalized, leak=leak,
               snr_ref_db=snr_ref_db, snr_err_db=snr_err_db, seed=seed,
               attenuation_db=r.attenuation_db, residual_db=r.residual_db, uncontrolled_db=r.uncontrolled_db,
               rms_uncontrolled_m_s2=r.rms_uncontrolled_m_s2, rms_residual_m_s2=r.rms_residual_m_s2,
               force_n=[f * scale for f in r.force_amp_n], force_phase_deg=np.rad2deg(r.force_phase_rad).tolist(),
               force_reported_as="torque / R_g" if concept in TORQUE else "force",
               force_peak_n=r.force_peak_n * scale, stroke_m=r.stroke_m,
               voltage_v=None, current_a=None, power_va=None, voltage_fd_v=None, td_vs_fd_db=None,
               converged_s=r.converged_s, diverged=r.diverged, diverged_at_s=r.diverged_at_s, verdict=r.verdict,
               saturated=r.saturated, within_limits=bool(not r.diverged and not r.saturated))
    if concept in STACK and not r.diverged:
        hrr = plant.receptance(np.array(cfg.harmonics) * mesh_hz)[:, 1, 1]
        pz_p = scn.piezo
        pz = piezo_from_result(r, hrr, k_p_n_per_m=pz_p.stiffness_n_per_m, d33_m_per_v=pz_p.d33_m_per_v,
                               c0_f=pz_p.capacitance_f, k2=pz_p.coupling_k2, v_max_v=pz_p.v_max_v,
                               stroke_max_m=pz_p.stroke_m)
        out.update(voltage_v=pz.voltage_amp_v, current_a=pz.current_amp_a, power_va=pz.power_va,
                   voltage_fd_v=pz.voltage_fd_amp_v, td_vs_fd_db=pz.td_vs_fd_db, voltage_swing_v=pz.v_swing_v,
                   within_limits=bool(out["within_limits"] and pz.within_limits), piezo_verdict=pz.verdict)
    out = to_jsonable(out)
    return (out, r) if keep_result else out


def _write_out(outdir, js, r):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.signal import welch

    d = Path(outdir)
    atomic_write_json(d / "fxlms.json", js)
    atomic_savez(d / "fxlms.npz", **r.histories())
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(r.lc_t_s, r.lc_db)
    ax.set(xlabel="t [s]", ylabel="mean square error [dB re 1 (m/s^2)^2]", title=f"learning curve ({r.verdict})")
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
    f, p0 = welch(r.tail_e_uncontrolled, fs=r.fs_hz, nperseg=n)
    _, p1 = welch(r.tail_e, fs=r.fs_hz, nperseg=n)
    ax.semilogy(f, p0, label="uncontrolled")
    ax.semilogy(f, np.maximum(p1, 1e-300), label="controlled")
    ax.set(xlabel="f [Hz]", ylabel="PSD [(m/s^2)^2/Hz]", title="housing acceleration (steady tail)")
    ax.legend()
    ax.grid(True)
    atomic_savefig(fig, d / "spectra.png", dpi=110)
    plt.close(fig)


def cmd_fxlms(args) -> int:
    from avc.scenario import load_scenario

    scn = load_scenario(args.scenario, args.overrides)
    js, r = fxlms_case(scn, args.concept, args.mesh_hz, args.harmonics, args.duration_s, args.form, args.taps,
                       args.mu, args.normalized, args.leak, args.model, args.model_phase_error_deg,
                       args.snr_ref_db, args.snr_err_db, args.seed, args.variant, keep_result=True)
    if args.out:
        _write_out(args.out, js, r)
    if args.json:
        print(json.dumps(js, indent=2, allow_nan=False))
    else:
        h = js["harmonics"]
        print(f"{js['concept']} ({js['variant']}), mesh {js['mesh_hz']:.1f} Hz, fs {js['fs_hz']:.0f} Hz, "
              f"{js['form']} FxLMS, model {js['model']}, delay {js['delay_samples']} sample(s), mu {js['mu']:.3g}"
              f" (bound {js['mu_max']:.3g})" if js["mu_max"] is not None else "")
        print(f"  {js['verdict']}")
        for i, k in enumerate(h):
            line = (f"  h{k}: {js['uncontrolled_db'][i]:7.1f} -> {js['residual_db'][i]:7.1f} dB re 1 m/s^2 "
                    f"(attenuation {js['attenuation_db'][i]:.1f} dB), force {js['force_n'][i]:.4g} N")
            if js["voltage_v"] is not None:
                line += (f", V {js['voltage_v'][i]:.4g} V (paper's x_r=H_rr F_r: {js['voltage_fd_v'][i]:.4g} V), "
                         f"I {js['current_a'][i]:.4g} A, {js['power_va'][i]:.4g} VA")
            print(line)
        print(f"  within limits: {js['within_limits']}" + (f" ({js['piezo_verdict']})" if "piezo_verdict" in js else ""))
    return 0


def noise_sweep(scn, concept: str, mesh_hz: float = 300.0, snrs_db=(0, 10, 20, 30, 40), duration_s: float = 2.0,
                form: str = "narrowband", taps: int = 32, seed: int = 0, variant=None) -> dict:
    """Reference-noise and sensor-noise sweeps. Per SNR: simulated line residual (dB re 1 m/s^2) and
    the Eq. 21 prediction at the line, uncontrolled - 10 log10(1 + SNR_r) for reference noise, and
    the sensor-noise floor in the DFT bin, 10 log10(4 sigma_m2^2 / N_w), for sensor noise."""
    from avc.closedloop import _tail_window

    rows = []
    for which in ("reference", "sensor"):
        for snr in snrs_db:
            kw = dict(snr_ref_db=snr) if which == "reference" else dict(snr_err_db=snr)
            js, r = fxlms_case(scn, concept, mesh_hz, 1, duration_s, form, taps, seed=seed, variant=variant,
                               keep_result=True, **kw)
            unc = js["uncontrolled_db"][0]
            if which == "reference":
                pred = unc - 10 * math.log10(1 + 10 ** (snr / 10))
            else:
                nw = _tail_window(len(r.tail_e), r.fs_hz, mesh_hz)
                sigma2 = js["rms_uncontrolled_m_s2"] ** 2 / 10 ** (snr / 10)
                pred = 10 * math.log10(4 * sigma2 / nw)
            rows.append(dict(noise=which, snr_db=snr, residual_db=js["residual_db"][0], eq21_db=pred,
                             uncontrolled_db=unc, attenuation_db=js["attenuation_db"][0],
                             difference_db=js["residual_db"][0] - pred, diverged=js["diverged"]))
    return to_jsonable(dict(concept=concept, mesh_hz=mesh_hz, form=form, rows=rows,
                            note="Eq. 21 at the line: reference noise -> uncontrolled - 10 log10(1 + SNR_r) "
                                 "(coherence limit); sensor noise -> the noise's own DFT-bin level. The tonal "
                                 "loop beats the coherence limit with WHITE reference noise: the noise reaches "
                                 "the error through the delayed S only, uncorrelated with r_hat at the same "
                                 "sample, so W is not shrunk (the broadband Wiener case, where Eq. 20-21 hold "
                                 "to 1.5 dB, is in tests/test_fxlms_theory.py)."))


def cmd_noise(args) -> int:
    from avc.scenario import load_scenario

    scn = load_scenario(args.scenario, args.overrides)
    try:
        snrs = [float(s) for s in args.snrs_db.split(",") if s.strip()]
    except ValueError:
        raise InputError(f"--snrs-db must be comma-separated numbers, got {args.snrs_db!r}") from None
    js = noise_sweep(scn, args.concept, args.mesh_hz, snrs, args.duration_s, args.form, args.taps, args.seed,
                     args.variant)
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
            ax.plot([r["snr_db"] for r in rr], [r["eq21_db"] for r in rr], mk + "--", label=f"{which}: Eq. 21")
        ax.set(xlabel="SNR [dB]", ylabel="line residual [dB re 1 m/s^2]")
        ax.legend()
        ax.grid(True)
        atomic_savefig(fig, d / "noise.png", dpi=110)
        plt.close(fig)
    if args.json:
        print(json.dumps(js, indent=2, allow_nan=False))
    else:
        print(f"{js['concept']}, mesh {js['mesh_hz']:.1f} Hz, {js['form']}: {js['note']}")
        for r in js["rows"]:
            print(f"  {r['noise']:9s} SNR {r['snr_db']:5.1f} dB: simulated {r['residual_db']:7.1f} dB, "
                  f"Eq. 21 {r['eq21_db']:7.1f} dB (diff {r['difference_db']:+.1f})")
    return 0
