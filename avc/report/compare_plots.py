"""Plots of ``avc compare``: convergence, force and piezo drive against frequency (Fig. 10-11 analogues
with the FxLMS points on them), residual spectra, and the absorber beside the active concepts."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from avc.io import atomic_savefig
from avc.report.plots import (PNG_KW, STYLE, _band, draw_piezo_limits, envelope, fit_layout, legend_outside,
                              light_log_axis, subplots)
from avc.report.spectrum import welch_psd


FIGURES = ("convergence.png", "force_vs_frequency.png", "piezo_vs_frequency.png", "residual_spectra.png",
           "absorber_vs_active.png")


def compare_plots(cmp, out_dir, piezo=None) -> list:
    """Write the PNGs into ``out_dir``, each atomically; returns [(file name, caption)] in FIGURES order."""
    made = []
    for name, cap, fig in compare_figures(cmp, piezo):
        fit_layout(fig, 110)
        atomic_savefig(fig, Path(out_dir) / name, dpi=110, **PNG_KW)
        made.append((name, cap))
    return made


def _spectra_hz(cmp) -> float:
    """The mesh frequency of residual_spectra.png: the second fixed one (300 Hz by default)."""
    fixed = cmp.settings.get("fixed_mesh_hz") or cmp.settings["mesh_hz"]
    return fixed[min(1, len(fixed) - 1)]


def caption(cmp, name) -> str:
    """The caption of figure ``name`` in report.md."""
    return {"convergence.png": "Convergence of each concept (learning curves)",
            "force_vs_frequency.png": "Required force: frequency domain (lines) and FxLMS (circles)",
            "piezo_vs_frequency.png": "Piezo voltage, stroke, current and power of concepts 3 and 4, "
                                      "with the stack's voltage and stroke limits",
            "residual_spectra.png": f"Residual spectra before and after control at {_spectra_hz(cmp):g} Hz",
            "absorber_vs_active.png": "Attenuation: active concepts beside the absorber"}[name]


def compare_figures(cmp, piezo=None, only=None) -> list:
    """[(file name, caption, Figure)] of the compare report (not saved). ``piezo``: the stack's
    PiezoParams (its +-v_max/2 and stroke limits are drawn on the piezo figure); ``only``: the file
    names to make (default all, in FIGURES order)."""
    from plant.piezo import PiezoParams

    piezo = piezo or PiezoParams()
    mesh = cmp.settings["mesh_hz"]
    concepts = list(dict.fromkeys(r["concept"] for r in cmp.rows if r["concept"] != "absorber"))
    made = []
    names = ", ".join(sorted({c[1] for c in concepts}))
    band = cmp.band
    want = (lambda name: True) if only is None else (lambda name: name in only)

    if want("convergence.png"):
        fig, axes = subplots(len(mesh), 1, figsize=(8.5, 2.4 * len(mesh)), sharex=True, squeeze=False)
        for ax, f in zip(axes[:, 0], mesh):
            for c in concepts:
                r = cmp.results[(c, f)]
                col, ls, lab = STYLE[c]
                ax.plot(*envelope(r.lc_t_s, r.lc_db), color=col, ls=ls, label=lab)
                if r.lc_db_uncontrolled is not None:
                    ax.plot(*envelope(r.lc_t_s, r.lc_db_uncontrolled), color=col, ls=":", lw=0.7)
                t_c = next(x["converged_s"] for x in cmp.rows if x["concept"] == c and x["mesh_hz"] == f)
                if t_c is not None:            # where the run's verdict says it converged
                    ax.plot([t_c], [float(np.interp(t_c, r.lc_t_s, r.lc_db))], marker="v", ms=6, color=col,
                            ls="none", gid="converged")
            ax.set_ylabel("mean square (rms^2)\n[dB re 1 (m/s^2)^2]", fontsize=8)
            ax.set_title(f"concepts {names}, mesh {f:.4g} Hz", fontsize=9)
            ax.grid(True, alpha=0.3)
        ax0 = axes[0, 0]
        ax0.plot([], [], color="grey", ls=":", lw=0.7, label="uncontrolled\n(same sensor noise)")
        ax0.plot([], [], color="grey", marker="v", ls="none", label="converged (the\nrun's verdict)")
        legend_outside(ax0, fontsize=7)
        axes[-1, 0].set_xlabel("time [s]")
        fig.suptitle("Convergence: mean-square measured housing acceleration [dB re 1 (m/s^2)^2]", fontsize=9)
        made.append(("convergence.png", caption(cmp, "convergence.png"), fig))

    if want("force_vs_frequency.png"):
        fig, ax = subplots(figsize=(8.5, 4.2))
        for c in concepts:
            col, ls, lab = STYLE[c]
            ax.semilogy(band.f_hz, band.force_n(c), color=col, ls=ls, label=f"{lab}, Eq. 13")
            pts = [(r["mesh_hz"], r["force_n"]) for r in cmp.rows if r["concept"] == c and r.get("converged", True)]
            if pts:
                ax.semilogy(*zip(*pts), "o", color=col, ms=6, mfc="none")
        ax.plot([], [], "o", color="grey", mfc="none", label="converged FxLMS")
        for i, x in enumerate(band.crosspoints_hz if {"c3", "c4"} <= set(band.force) else []):
            ax.axvline(x, color="grey", lw=0.8)
            ax.plot([x], [float(np.interp(x, band.f_hz, band.force_n("c3")))], "kD", ms=7, mfc="none", mew=1.5,
                    gid="crosspoint", label=f"3/4 cross-point, {x:.0f} Hz" if i == 0 else None)
        ax.set_xlabel("mesh frequency [Hz]")
        ax.set_ylabel("actuator force, peak [N]\n(torque as T/R_g)")
        ax.set_title(f"Force against frequency (Fig. 10 analogue), concepts {names}, {_band(band.f_hz)}", fontsize=10)
        light_log_axis(ax)
        ax.grid(True, which="both", alpha=0.3)
        legend_outside(ax, fontsize=7)
        made.append(("force_vs_frequency.png", caption(cmp, "force_vs_frequency.png"), fig))

    if want("piezo_vs_frequency.png"):
        fig, axes = subplots(4, 1, figsize=(8.5, 9.5), sharex=True)
        for c in ("c3", "c4"):
            if c not in band.piezo:
                continue
            col, ls, lab = STYLE[c]
            pz = band.piezo[c]
            rows = [r for r in cmp.rows if r["concept"] == c and r["voltage_v"] is not None]
            for ax, fd, key, scale in ((axes[0], np.abs(pz.voltage_v), "voltage_v", 1.0),
                                       (axes[1], pz.stroke_m * 1e6, "stroke_m", 1e6),
                                       (axes[2], np.abs(pz.current_a) * 1e3, "current_ma", 1.0),
                                       (axes[3], pz.power_va, "power_va", 1.0)):
                ax.semilogy(band.f_hz, fd, color=col, ls=ls, label=f"{lab}, Eqs. 15-19")
                if key == "stroke_m":              # peak |x_r| of the run (not in the table rows)
                    vals = [(r["mesh_hz"], getattr(cmp.results.get((c, r["mesh_hz"])), "stroke_m", None)) for r in rows]
                else:
                    vals = [(r["mesh_hz"], r.get(key)) for r in rows]
                pts = [(f, v * scale) for f, v in vals if v is not None]
                if pts:
                    ax.semilogy(*zip(*pts), "s", color=col, mfc="none",
                                label=f"{lab}, time domain\n(TE moves the stack too)")
        draw_piezo_limits(axes[0], axes[1], piezo)
        for ax, lab in zip(axes, ("voltage, peak [V]", "stroke |x_r|, peak [um]", "current, peak [mA]",
                                  "apparent power\n(peak amplitudes) [VA]")):
            ax.set_ylabel(lab, fontsize=9)
            light_log_axis(ax)
            ax.grid(True, which="both", alpha=0.3)
        for ax in axes[:2]:
            legend_outside(ax, fontsize=7)
        axes[-1].set_xlabel("mesh frequency [Hz]")
        axes[0].set_title(f"Piezo drive (Fig. 11 analogue), concepts 3, 4, {_band(band.f_hz)}", fontsize=10)
        made.append(("piezo_vs_frequency.png", caption(cmp, "piezo_vs_frequency.png"), fig))

    if want("residual_spectra.png"):
        f_sp = _spectra_hz(cmp)
        fig, axes = subplots(len(concepts), 1, figsize=(8.5, 2.0 * len(concepts)), sharex=True, squeeze=False)
        for ax, c in zip(axes[:, 0], concepts):
            r = cmp.results[(c, f_sp)]
            n = min(len(r.tail_e), 4096)
            fq, p0 = welch_psd(r.tail_e_uncontrolled_measured[:, 0], r.fs_hz, n)
            _, p1 = welch_psd(r.tail_e_measured[:, 0], r.fs_hz, n)
            f_max = min(4 * f_sp, r.fs_hz / 2)
            k = min(int(np.searchsorted(fq, f_max, side="right")) + 1, len(fq))   # the bins shown, and one past
            ax.plot(fq[:k], 10 * np.log10(np.maximum(p0[:k], 1e-300)), color="grey",
                    label="uncontrolled (same sensor noise)")
            ax.plot(fq[:k], 10 * np.log10(np.maximum(p1[:k], 1e-300)), color=STYLE[c][0], label="controlled")
            ax.set_xlim(0, f_max)
            ax.set_ylabel("PSD (rms^2/Hz)\n[dB re 1 (m/s^2)^2/Hz]", fontsize=7)
            ax.set_title(f"{STYLE[c][2]}, mesh {f_sp:.4g} Hz", fontsize=8)
            ax.grid(True, alpha=0.3)
            legend_outside(ax, fontsize=7)
        axes[-1, 0].set_xlabel("frequency [Hz]")
        fig.suptitle(f"Measured housing acceleration spectra at mesh {f_sp:.4g} Hz (PSD, mean square per Hz), "
                     "steady tail", fontsize=10)
        made.append(("residual_spectra.png", caption(cmp, "residual_spectra.png"), fig))

    if want("absorber_vs_active.png"):
        fig, ax = subplots(figsize=(8.5, 4))
        names = concepts + ["absorber"]
        names_n = ", ".join(sorted({c[1] for c in concepts}))
        width = 0.8 / len(names)
        x = np.arange(len(mesh))
        for k, c in enumerate(names):
            vals = [next(r["attenuation_db"] for r in cmp.rows if r["concept"] == c and r["mesh_hz"] == f)
                    for f in mesh]
            vals = [np.nan if v is None else v for v in vals]   # a diverged run has no attenuation figure
            col = STYLE[c][0] if c in STYLE else "k"
            bars = ax.bar(x + (k - len(names) / 2 + 0.5) * width, vals, width, color=col,
                          label=STYLE[c][2] if c in STYLE else "passive absorber\n(against the rotor\nwithout it)")
            for b, v in zip(bars, vals):
                if v < 0:                      # a minus reads as a reduction: say it in words
                    ax.annotate("louder", (b.get_x() + b.get_width() / 2, v), xytext=(0, -2),
                                textcoords="offset points", ha="center", va="top", fontsize=6, gid="louder")
        ax.set_xticks(x, [f"{f:.4g}" for f in mesh])
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("mesh frequency [Hz]")
        ax.set_ylabel("attenuation of the mesh line, peak\nlevel [dB] (> 0 quieter, < 0 louder)")
        ax.set_title(f"Concepts {names_n} and the passive absorber at {', '.join(f'{f:.4g}' for f in mesh)} Hz",
                     fontsize=10)
        ax.grid(True, axis="y", alpha=0.3)
        legend_outside(ax, fontsize=7)
        made.append(("absorber_vs_active.png", caption(cmp, "absorber_vs_active.png"), fig))
    return made
