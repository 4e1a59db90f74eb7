"""Plots and files of ``avc absorber``: the slow-flow figures (Figs. 3, 6, 7, 8 analogues) of
:func:`avc.studies.absorber.slowflow_study` and the time histories of
:func:`avc.studies.absorber.simulate_case` (npz and PNGs), all written atomically."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from avc.io import atomic_savefig, atomic_savez
from avc.report.plots import legend_outside, subplots
from avc.scenario import AbsorberScenario
from avc.studies.absorber import PAPER_TABLE3
from plant import absorber as A


def slowflow_plots(scn: AbsorberScenario, study: dict, out_dir) -> list:
    """Figs. 3, 6, 7 and 8 analogues as PNGs in ``out_dir``; returns the paths."""
    p = scn.params
    model = study["model"]
    out = Path(out_dir)
    paths = []
    t1 = study["t1_end"]
    v = study["v"]
    f1 = f"absorber on the gear torsional mode, omega1 = {A.omega1_rad_s(p) / (2 * math.pi):.4g} Hz"
    # Fig. 3: undamped exchange at σ = 0
    T = np.linspace(0.0, min(t1, 100.0), 2001)
    a1, a2 = A.slowflow_closed(p, T, 0.0, 0.0, 0.0, model=model)
    fig, ax = subplots(figsize=(7, 4))
    ax.plot(T, a1, label="a1 (gear torsional mode)")
    ax.plot(T, a2 * math.sqrt(v), "--", label="sqrt(v) a2 (absorber mode)")
    ax.plot(T, np.sqrt(a1 ** 2 + v * a2 ** 2), ":", label="sqrt(a1^2 + v a2^2)")
    _finish(fig, ax, out / "fig3_exchange.png", f"Fig. 3: undamped 1:1 exchange, sigma = 0 ({model}),\n{f1}",
            "slow time T1 [-]", "modal amplitude, peak [-]")
    paths.append(out / "fig3_exchange.png")
    # Fig. 6: damping
    fig, axs = subplots(1, 2, figsize=(12, 4))
    T = np.linspace(0.0, min(t1, 200.0), 2001)
    for x2 in study["decay"]["xi2"]:
        a1p, _ = A.slowflow_closed(p, T, 0.0, p.xi1_slow, x2, model=model)
        a1s, _ = A.slowflow_closed(p, T, 0.0, p.xi1_slow / p.epsilon, x2 / p.epsilon, model=model)
        axs[0].plot(T, a1p, label=f"xi2 = {x2:g} (printed)")
        axs[1].plot(T, a1s, label=f"xi2 = {x2:g} (xi/eps)")
    for ax, t in zip(axs, ("(i) as printed", "(ii) xi/eps")):
        ax.set_xlabel("slow time T1 [-]")
        ax.set_ylabel("a1, peak [-]")
        ax.set_title(f"Fig. 6 {t}, sigma = 0", fontsize=10)
        ax.grid(True, alpha=0.3)
        legend_outside(ax, fontsize=7)
    fig.suptitle(f"Fig. 6: damping ({model}), {f1}", fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, out / "fig6_damping.png", dpi=120)
    paths.append(out / "fig6_damping.png")
    # Fig. 6b: decay rate vs ξ2
    xs = np.linspace(0.0, 2.5 * study["decay"]["optimum_scaled"]["xi2_closed"], 400)
    fig, ax = subplots(figsize=(7, 4))
    ax.plot(xs, A.decay_rate(p, xs, model, reading="scaled") * p.epsilon * A.omega1_rad_s(p),
            label="reading (ii) xi/eps")
    ax.plot(xs, A.decay_rate(p, xs, model, reading="printed") * p.epsilon * A.omega1_rad_s(p),
            label="reading (i) as printed")
    ax.axvline(0.007, color="k", ls=":", label="paper's best xi2 = 0.007")
    _finish(fig, ax, out / "fig6_decay_rate.png", f"decay rate of the slow flow, sigma = 0 ({model}),\n{f1}",
            "absorber damping ratio xi2 [-]", "decay rate [1/s]")
    paths.append(out / "fig6_decay_rate.png")
    # Fig. 7: a1 over slow time for several σ, one panel each (on one axes the exchanges hide each other),
    # over four of the slowest exchange's periods (over all of T1 they fill the panels solid)
    T = np.linspace(0.0, t1, 8001)
    t_win = min(t1, 4.0 * max(exchange_period(T, A.slowflow_closed(p, T, s, model=model)[0]) for s in FIG7_SIGMAS))
    Tw = np.linspace(0.0, t_win, 4001)
    fig, axs = subplots(len(FIG7_SIGMAS), 1, figsize=(7, 1.4 * len(FIG7_SIGMAS) + 1.2), sharex=True, sharey=True)
    for k, (ax, s) in enumerate(zip(axs, FIG7_SIGMAS)):
        a1, _ = A.slowflow_closed(p, Tw, s, model=model)
        ax.plot(Tw, a1 * 1e5, lw=0.9, color=f"C{k}", label=f"sigma = {s:g}")
        ax.set_ylabel("a1, peak\n[x 1e-5]", fontsize=8)
        ax.grid(True, alpha=0.3)
        legend_outside(ax, fontsize=7)
    axs[-1].set_xlabel("slow time T1 [-]")
    axs[0].set_title(f"Fig. 7: a1 against detuning ({model}),\n{f1}", fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, out / "fig7_sigma.png", dpi=120)
    paths.append(out / "fig7_sigma.png")
    # Fig. 8: Δa1 vs σ with half-power levels
    fig, ax = subplots(figsize=(7, 4))
    sf = np.linspace(min(study["sigma"]), max(study["sigma"]), 600)
    ax.plot(sf, A.delta_a1_closed(p, sf, model) * 1e5, label="closed form")
    ax.plot(study["sigma"], study["delta_a1"], "o", label="slow flow, max over T1")
    ks = sorted(PAPER_TABLE3)
    ax.plot(ks, [PAPER_TABLE3[k] for k in ks], "x", label="paper Table 3")
    dmax = max(study["delta_a1"])
    ax.axhline(dmax / 2, color="k", ls=":", lw=0.8, label="max/2")
    ax.axhline(dmax / math.sqrt(2), color="k", ls="--", lw=0.8, label="max/sqrt(2)")
    _finish(fig, ax, out / "fig8_bandwidth.png", f"Fig. 8: energy transfer against detuning ({model}),\n{f1}",
            "detuning sigma [-]", "delta a1, peak [x 1e-5]")
    paths.append(out / "fig8_bandwidth.png")
    return paths


FIG7_SIGMAS = (-0.4, -0.2, 0.0, 0.2, 0.35)


def exchange_period(T, a1) -> float:
    """The period of the energy exchange in ``a1(T)``: the median spacing of its local maxima (all of
    ``T`` when it has fewer than two)."""
    a1 = np.asarray(a1)
    peaks = np.flatnonzero((a1[1:-1] > a1[:-2]) & (a1[1:-1] >= a1[2:])) + 1
    return float(np.median(np.diff(T[peaks]))) if len(peaks) >= 2 else float(T[-1] - T[0])


def _finish(fig, ax, path, title, xlabel, ylabel):
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    legend_outside(ax)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)


def simulate_outputs(result: dict, out_dir) -> list:
    """Write the npz of all runs and one time-history PNG per row group; returns the paths."""
    out = Path(out_dir)
    case = result["case"]
    series = result["_series"]
    paths = [out / f"absorber_{case}.npz"]
    atomic_savez(paths[0], **series)
    groups = []
    for r in result["rows"]:
        if r["group"] not in groups:
            groups.append(r["group"])
    for gi, g in enumerate(groups):
        rows = [r for r in result["rows"] if r["group"] == g]
        fig, axs = subplots(2, 1, figsize=(10, 6), sharex=True)
        wo = rows[0]["series"]["without"]
        t = series[f"{wo}_tblock_s"]
        axs[0].fill_between(t, series[f"{wo}_delta_min_m"] * 1e6, series[f"{wo}_delta_max_m"] * 1e6,
                            color="0.6", alpha=0.6, lw=0, label="without absorber (locked)")
        for r in rows:
            k = r["series"]["with"]
            axs[0].plot(series[f"{k}_t_s"], series[f"{k}_amp_m"] * 1e6, lw=1, label=f"{r['label']}: amplitude")
            axs[1].plot(series[f"{k}_tblock_s"][: len(series[f"{k}_x_m"]) - 1], series[f"{k}_x_m"][1:] * 1e6,
                        lw=0.5, label=r["label"])
        axs[0].plot(series[f"{wo}_t_s"], series[f"{wo}_amp_m"] * 1e6, "k--", lw=1, label="without: amplitude")
        axs[0].set_ylabel("LOA deflection delta [um]:\nrange, and amplitude (peak)", fontsize=9)
        axs[1].set_ylabel("absorber x [um]\n(instantaneous, sampled)", fontsize=9)
        axs[1].set_xlabel("time t [s]")
        wm = rows[0].get("mesh_freq_rad_s")
        f_txt = f"mesh {wm / (2 * math.pi):.4g} Hz" if wm else "no mesh forcing (0 Hz)"
        axs[0].set_title(f"internal-resonance absorber, case {case} ({result['model']}), {f_txt}:\n{g}", fontsize=9)
        for ax in axs:
            ax.grid(True, alpha=0.3)
            legend_outside(ax, fontsize=7)
        fig.tight_layout()
        path = out / f"absorber_{case}_{gi}.png"
        atomic_savefig(fig, path, dpi=110)
        paths.append(path)
    return paths
