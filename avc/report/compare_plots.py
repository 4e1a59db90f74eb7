"""Plots of ``avc compare``: convergence, force and piezo drive against frequency (Fig. 10-11 analogues
with the FxLMS points on them), residual spectra, and the absorber beside the active concepts."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from avc.io import atomic_savefig
from avc.report.plots import STYLE, _fig


def compare_plots(cmp, out_dir) -> list:
    """Returns [(file name, caption)] of the PNGs written into ``out_dir``."""
    from scipy.signal import welch

    plt = _fig()
    out = Path(out_dir)
    mesh = cmp.settings["mesh_hz"]
    concepts = list(dict.fromkeys(r["concept"] for r in cmp.rows if r["concept"] != "absorber"))
    made = []

    fig, axes = plt.subplots(len(mesh), 1, figsize=(7, 2.4 * len(mesh)), sharex=True, squeeze=False)
    for ax, f in zip(axes[:, 0], mesh):
        for c in concepts:
            r = cmp.results[(c, f)]
            col, ls, lab = STYLE[c]
            ax.plot(r.lc_t_s, r.lc_db, color=col, ls=ls, label=lab)
            if r.lc_db_uncontrolled is not None:
                ax.plot(r.lc_t_s, r.lc_db_uncontrolled, color=col, ls=":", lw=0.7)
        ax.set_ylabel("MSE [dB re 1 (m/s^2)^2]")
        ax.set_title(f"mesh {f:g} Hz", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle("Convergence: mean-square measured housing acceleration [dB re 1 (m/s^2)^2]; dotted: "
                 "uncontrolled with the same sensor noise", fontsize=9)
    fig.tight_layout()
    atomic_savefig(fig, out / "convergence.png", dpi=110)
    plt.close(fig)
    made.append(("convergence.png", "Convergence of each concept (learning curves)"))

    band = cmp.band
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for c in concepts:
        col, ls, lab = STYLE[c]
        ax.semilogy(band.f_hz, band.force_n(c), color=col, ls=ls, label=f"{lab}, Eq. 13")
        pts = [(r["mesh_hz"], r["force_n"]) for r in cmp.rows if r["concept"] == c and r.get("converged", True)]
        if pts:
            ax.semilogy(*zip(*pts), "o", color=col, ms=6, mfc="none")
    ax.set_xlabel("mesh frequency [Hz]")
    ax.set_ylabel("actuator force [N] (torque as T/R_g)")
    ax.set_title("Force against frequency (Fig. 10 analogue); circles: converged FxLMS", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, out / "force_vs_frequency.png", dpi=110)
    plt.close(fig)
    made.append(("force_vs_frequency.png", "Required force: frequency domain (lines) and FxLMS (circles)"))

    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for c in ("c3", "c4"):
        if c not in band.piezo:
            continue
        col, ls, lab = STYLE[c]
        pz = band.piezo[c]
        rows = [r for r in cmp.rows if r["concept"] == c and r["voltage_v"] is not None]
        for ax, fd, key, scale in ((axes[0], np.abs(pz.voltage_v), "voltage_v", 1.0),
                                   (axes[1], np.abs(pz.current_a) * 1e3, "current_ma", 1.0),
                                   (axes[2], pz.power_va, "power_va", 1.0)):
            ax.semilogy(band.f_hz, fd, color=col, ls=ls, label=f"{lab}, Eqs. 15-19")
            if rows:
                ax.semilogy([r["mesh_hz"] for r in rows], [r[key] * scale for r in rows], "s", color=col, mfc="none",
                            label=f"{lab}, time domain (TE moves the stack too)")
    for ax, lab in zip(axes, ("voltage [V]", "current [mA]", "apparent power [VA]")):
        ax.set_ylabel(lab)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("mesh frequency [Hz]")
    axes[0].set_title("Piezo drive (Fig. 11 analogue)", fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, out / "piezo_vs_frequency.png", dpi=110)
    plt.close(fig)
    made.append(("piezo_vs_frequency.png", "Piezo voltage, current and power of concepts 3 and 4"))

    fixed = cmp.settings.get("fixed_mesh_hz") or mesh
    f_sp = fixed[min(1, len(fixed) - 1)]
    fig, axes = plt.subplots(len(concepts), 1, figsize=(7, 2.0 * len(concepts)), sharex=True, squeeze=False)
    for ax, c in zip(axes[:, 0], concepts):
        r = cmp.results[(c, f_sp)]
        n = min(len(r.tail_e), 4096)
        fq, p0 = welch(r.tail_e_uncontrolled_measured[:, 0], fs=r.fs_hz, nperseg=n)
        _, p1 = welch(r.tail_e_measured[:, 0], fs=r.fs_hz, nperseg=n)
        ax.plot(fq, 10 * np.log10(np.maximum(p0, 1e-300)), color="grey", label="uncontrolled (same sensor noise)")
        ax.plot(fq, 10 * np.log10(np.maximum(p1, 1e-300)), color=STYLE[c][0], label="controlled")
        ax.set_xlim(0, min(4 * f_sp, r.fs_hz / 2))
        ax.set_ylabel("PSD [dB re 1 (m/s^2)^2/Hz]", fontsize=7)
        ax.set_title(STYLE[c][2], fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel("frequency [Hz]")
    fig.suptitle(f"Measured housing acceleration spectra at mesh {f_sp:g} Hz [dB re 1 (m/s^2)^2/Hz], steady tail",
                 fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, out / "residual_spectra.png", dpi=110)
    plt.close(fig)
    made.append(("residual_spectra.png", f"Residual spectra before and after control at {f_sp:g} Hz"))

    fig, ax = plt.subplots(figsize=(7, 4))
    names = concepts + ["absorber"]
    width = 0.8 / len(names)
    x = np.arange(len(mesh))
    for k, c in enumerate(names):
        vals = [next(r["attenuation_db"] for r in cmp.rows if r["concept"] == c and r["mesh_hz"] == f) for f in mesh]
        vals = [np.nan if v is None else v for v in vals]   # a diverged run has no attenuation figure
        col = STYLE[c][0] if c in STYLE else "k"
        ax.bar(x + (k - len(names) / 2 + 0.5) * width, vals, width, color=col,
               label=STYLE[c][2] if c in STYLE else "passive absorber")
    ax.set_xticks(x, [f"{f:.4g} Hz" for f in mesh])
    ax.set_ylabel("attenuation at the mesh line [dB]")
    ax.set_title("Active concepts and the passive absorber", fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, out / "absorber_vs_active.png", dpi=110)
    plt.close(fig)
    made.append(("absorber_vs_active.png", "Attenuation: active concepts beside the absorber"))
    return made
