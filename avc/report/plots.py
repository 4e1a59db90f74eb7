"""Plots of the frequency-domain study, one per paper figure (matplotlib, Agg, atomic PNGs)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from avc.io import atomic_savefig

STYLE = {"c1_torque": ("C0", "-", "concept 1, torque (T/R_g)"), "c1_force": ("C1", "--", "concept 1, force"),
         "c2": ("C2", "-.", "concept 2 (T/R_g)"), "c3": ("C3", ":", "concept 3, bearing"),
         "c4": ("C4", "-", "concept 4, shaft")}


def _fig():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(plt, fig, ax, path, title):
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)


def study_plots(study, out_dir) -> list:
    """Figs. 8, 9, 10, 11 and 13 analogues; returns the written paths."""
    from avc.studies.frequency import db

    plt = _fig()
    out_dir = Path(out_dir)
    f = study.f_hz
    w = 2 * np.pi * f
    paths = []
    var = f"({study.variant}-coordinate variant)" if study.variant == "single" else "(reaction variant)"

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(f, np.abs(study.mesh_force_n), "k", label=f"|F_mesh|, {study.te_m * 1e6:g} um TE")
    ax.set_xlabel("mesh frequency [Hz]")
    ax.set_ylabel("dynamic mesh force [N]")
    p = out_dir / "fig08_mesh_force.png"
    _finish(plt, fig, ax, p, "Fig. 8 analogue: dynamic mesh force (Eq. 10)")
    paths.append(p)

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(f, db(study.housing_accel_te["baseline"]), "k-.", lw=2, label=f"{study.te_m * 1e6:g} um TE")
    for c, h in study.h_hr.items():
        col, ls, lab = STYLE[c]
        ax.plot(f, db(w ** 2 * h), color=col, ls=ls, label=f"unit input, {lab.split(' (')[0]}")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("housing acceleration [dB re 1 m/s^2 per N or N m]")
    p = out_dir / "fig09_housing_response.png"
    _finish(plt, fig, ax, p, f"Fig. 9 analogue: housing response per unit actuation {var}")
    paths.append(p)

    fig, ax = plt.subplots(figsize=(7, 4))
    for c in study.force:
        col, ls, lab = STYLE[c]
        ax.semilogy(f, study.force_n(c), color=col, ls=ls, label=lab)
    for x in study.crosspoints_hz:
        ax.axvline(x, color="grey", lw=0.8)
    ax.set_xlabel("mesh frequency [Hz]")
    ax.set_ylabel("required actuation force [N]")
    p = out_dir / "fig10_required_force.png"
    _finish(plt, fig, ax, p, f"Fig. 10 analogue: required force (Eq. 13) {var}")
    paths.append(p)

    if study.piezo:
        fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
        for c, pz in study.piezo.items():
            col, ls, lab = STYLE[c]
            axes[0].semilogy(f, np.abs(pz.voltage_v), color=col, ls=ls, label=lab)
            axes[1].semilogy(f, np.abs(pz.current_a) * 1e3, color=col, ls=ls, label=lab)
            axes[2].semilogy(f, pz.power_va, color=col, ls=ls, label=lab)
        axes[0].set_ylabel("voltage [V]")
        axes[1].set_ylabel("current [mA]")
        axes[2].set_ylabel("apparent power [VA]")
        axes[2].set_xlabel("mesh frequency [Hz]")
        for a in axes[:2]:
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=8)
        axes[0].set_title("Fig. 11 analogue: piezo drive, corrected Eq. 17", fontsize=10)
        p = out_dir / "fig11_piezo.png"
        _finish(plt, fig, axes[2], p, "")
        paths.append(p)

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(f, study.si_db("c1_force"), "k", label="concepts 1, 3, 4 (baseline plant)")
    if "c2" in study.h_hte:
        ax.plot(f, study.si_db("c2"), "C2-.", label="concept 2 (76-DOF plant)")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("SI = 20 log10 |H_hTE| [dB re 1 m/m]")
    p = out_dir / "fig13_sensitivity_index.png"
    _finish(plt, fig, ax, p, "Fig. 13 analogue: sensitivity index (Eq. 22)")
    paths.append(p)
    return paths


def parametric_plot(rows, out_dir) -> Path:
    """Fig. 14 analogue: required forces of every parametric case, one panel each."""
    plt = _fig()
    n = len(rows)
    fig, axes = plt.subplots(n, 1, figsize=(7, 2.6 * n), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, row in zip(axes, rows):
        st = row["_study"]
        for c in st.force:
            col, ls, lab = STYLE[c]
            ax.semilogy(st.f_hz, st.force_n(c), color=col, ls=ls, label=lab)
        for x in st.crosspoints_hz:
            ax.axvline(x, color="grey", lw=0.8)
        ax.set_ylabel("force [N]")
        ax.set_title(f"d = {row['shaft_diameter_mm']:g} mm, K_b x {row['bearing_stiffness_scale']:g}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("mesh frequency [Hz]")
    fig.suptitle("Fig. 14 analogue: parametric study", fontsize=10)
    fig.tight_layout()
    p = Path(out_dir) / "fig14_parametric.png"
    atomic_savefig(fig, p, dpi=110)
    plt.close(fig)
    return p


def combine_plot(res, path) -> Path:
    """Forces of a combination, their sum and the best single concept; stack powers (avc.studies.combine)."""
    plt = _fig()
    f = res.f_hz
    st = res.stack_names
    n_ax = 2 if st else 1
    fig, axes = plt.subplots(n_ax, 1, figsize=(9, 3.6 * n_ax), sharex=True, squeeze=False)
    ax = axes[0, 0]
    for j, c in enumerate(res.concepts):
        col, ls, lab = STYLE[c]
        ax.semilogy(f, np.abs(res.force_n[:, j]), color=col, ls=ls, label=f"{lab}, combined")
    ax.semilogy(f, res.sum_force_n, "k-", lw=1.6, label="sum |F_j|, combined")
    ax.semilogy(f, res.best_single_force_n, color="grey", ls="--", lw=1.6, label="best single concept alone")
    ax.set_ylabel("force amplitude, peak [N]")
    ax.set_title(f"{'+'.join(res.concepts)} cancelling the housing response ({res.te_m * 1e6:g} um TE); "
                 f"effort: {res.effort}", fontsize=10)
    if st:
        ax = axes[1, 0]
        for c in st:
            col, ls, lab = STYLE[c]
            ax.semilogy(f, res.stacks[c]["power_va"], color=col, ls=ls, label=f"{lab}, combined")
        ax.semilogy(f, res.sum_power_va, "k-", lw=1.6, label="sum W_j, combined")
        ax.semilogy(f, res.best_single_power_va, color="grey", ls="--", lw=1.6,
                    label="best single stack alone")
        ax.set_ylabel("apparent power (Eq. 19, peak amplitudes) [VA]")
    axes[-1, 0].set_xlabel("mesh frequency [Hz]")
    for a in axes[:, 0]:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    path = Path(path)
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
    return path
