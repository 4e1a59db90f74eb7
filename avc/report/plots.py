"""Plots of the frequency-domain study, one per paper figure (matplotlib, Agg, atomic PNGs)."""
from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np

from avc.io import atomic_savefig

STYLE = {"c1_torque": ("C0", "-", "concept 1, torque (T/R_g)"), "c1_force": ("C1", "--", "concept 1, force"),
         "c2": ("C2", "-.", "concept 2 (T/R_g)"), "c3": ("C3", ":", "concept 3, bearing"),
         "c4": ("C4", "-", "concept 4, shaft")}


def subplots(nrows=1, ncols=1, **kw):
    """(Figure, axes) as ``matplotlib.pyplot.subplots`` makes them, but on a canvas of its own: an Agg
    Figure that pyplot never sees, so the caller's backend and figure list stay as they were and the
    figure is freed with its last reference. ``kw``: ``figsize`` for the Figure, the rest for
    ``Figure.subplots`` (sharex, squeeze, ...)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=kw.pop("figsize", None))
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, **kw)


def legend_outside(ax, fontsize=8, **kw):
    """A legend to the right of the axes, so it never covers data (tight_layout makes room)."""
    return ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kw)


PNG_KW = {"pil_kwargs": {"compress_level": 3}}   # zlib level 3: much less encoding time than 6, files barely larger


def fit_layout(fig, dpi, pad_in=None):
    """Margins and panel gaps of a one-column grid of panels made just wide enough for what sits
    around the axes: each panel's y axis (tick labels, label, offset text) on the left, its legend
    (:func:`legend_outside`) on the right, titles and legends above, x axes below, and the suptitle.

    What ``fig.tight_layout()`` does, measured with the renderer the save at ``dpi`` then draws
    with (the figure is set to ``dpi``), so the draw reuses the measured ticks and text: about as
    cheap as no layout at all, where tight_layout lays every figure out a second time. Any other
    arrangement of axes gets ``tight_layout``. ``pad_in``: the space at the edges and between the
    rows, tight_layout's default 1.08 font sizes if not given."""
    import matplotlib
    from matplotlib.transforms import Bbox

    if pad_in is None:
        pad_in = 1.08 * matplotlib.rcParams["font.size"] / 72.0

    axes = [a for a in fig.axes if a.get_visible()]
    specs = [a.get_subplotspec() for a in axes]
    if not axes or any(s is None for s in specs) or len({id(s.get_gridspec()) for s in specs}) != 1 \
            or specs[0].get_gridspec().ncols != 1:
        fig.tight_layout()
        return
    fig.set_dpi(dpi)
    r = fig.canvas.get_renderer()
    w_in, h_in = fig.get_size_inches()
    n = specs[0].get_gridspec().nrows
    above, below = [0.0] * n, [0.0] * n            # inches sticking out of each row's axes box
    left = right = 0.0
    for ax, s in zip(axes, specs):
        box = ax.get_window_extent(r)
        parts = [ax.xaxis.get_tightbbox(r), ax.yaxis.get_tightbbox(r)]
        parts += [t.get_window_extent(r) for t in (ax.title, ax._left_title, ax._right_title) if t.get_text()]
        if ax.get_legend() is not None:
            parts.append(ax.get_legend().get_window_extent(r))
        u = Bbox.union([box] + [b for b in parts if b is not None and np.all(np.isfinite(b.get_points()))])
        left = max(left, (box.x0 - u.x0) / dpi)
        right = max(right, (u.x1 - box.x1) / dpi)
        above[s.rowspan.start] = max(above[s.rowspan.start], (u.y1 - box.y1) / dpi)
        below[s.rowspan.stop - 1] = max(below[s.rowspan.stop - 1], (box.y0 - u.y0) / dpi)
    top = above[0] + pad_in
    sup = fig._suptitle
    if sup is not None and sup.get_text():
        sup.set_y(1.0 - pad_in / h_in)
        sup.set_verticalalignment("top")
        top += sup.get_window_extent(r).height / dpi + pad_in
    bottom = below[-1] + pad_in
    gap = max([below[i] + above[i + 1] + pad_in for i in range(n - 1)], default=0.0)
    h_ax = (h_in - top - bottom - (n - 1) * gap) / n
    l_in, r_in = left + pad_in, right + pad_in
    if h_ax <= 0.2 or w_in - l_in - r_in <= 0.2:   # the texts leave no room: let matplotlib squeeze
        fig.tight_layout()
        return
    fig.subplots_adjust(left=l_in / w_in, right=1.0 - r_in / w_in, bottom=bottom / h_in, top=1.0 - top / h_in,
                        hspace=gap / h_ax)


_SUP = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")
_MATHTEXT_POW = re.compile(r"^\$\\mathdefault\{(-?)(?:([0-9.]+)\\times)?(\d+)\^\{(-?\d+)\}\}\$$")


@functools.cache
def _log_classes():
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator

    class Log125Locator(LogLocator):
        """Minor ticks at 2 and 5 times each decade on an axis spanning more than two decades, at
        2-9 (matplotlib's 'auto') on a narrower one, where they carry the tick labels."""

        def tick_values(self, vmin, vmax):
            lo, hi = sorted((vmin, vmax))
            self._subs = np.array([2.0, 5.0]) if lo > 0 and hi / lo > 100.0 else "auto"
            return super().tick_values(vmin, vmax)

    class PlainLogFormatter(LogFormatterSciNotation):
        """matplotlib's log tick labels (the same ticks labelled) as plain text, 10\u207b\u00b3 for
        $10^{-3}$: no mathtext parsing and layout per label. Anything else stays mathtext."""

        def __call__(self, x, pos=None):
            s = super().__call__(x, pos)
            m = _MATHTEXT_POW.match(s)
            if m is None:
                return s
            sign, coeff, base, exp = m.groups()
            return ("\u2212" if sign else "") + (f"{coeff}\u00d7" if coeff else "") + base + exp.translate(_SUP)

    return Log125Locator, PlainLogFormatter


def light_log_axis(ax, axis="y"):
    """A log axis that is cheaper to lay out and draw, showing the same: minor ticks (and their
    grid lines) at 2 and 5 of each decade where it spans more than two decades (a quarter of the
    tick artists of 2-9), tick labels as plain text (10\u00b2) instead of mathtext."""
    loc, fmt = _log_classes()
    a = getattr(ax, f"{axis}axis")
    a.set_minor_locator(loc(base=10.0))
    a.set_major_formatter(fmt(base=10.0))
    a.set_minor_formatter(fmt(base=10.0, labelOnlyBase=False))


def envelope(x, y, n_bins=800):
    """(x, y) of a line with more points than an axes has pixel columns (2 * ``n_bins`` or more), cut
    to the lowest and the highest point of each of ``n_bins`` runs of samples, in their order, and
    the first and last point: the line covers the same pixels (peaks and dips stay) with a fraction
    of the vertices. Shorter lines, and lines with non-finite values (gaps), come back as they are."""
    x, y = np.asarray(x), np.asarray(y)
    n = len(y)
    if n <= 2 * n_bins or not np.all(np.isfinite(y)):
        return x, y
    m = -(-n // n_bins)                                    # samples per run
    runs = -(-n // m)
    yy = np.concatenate([y, np.full(runs * m - n, y[-1])]).reshape(runs, m)
    start = np.arange(runs) * m
    keep = np.concatenate([[0, n - 1], start + yy.argmin(axis=1), start + yy.argmax(axis=1)])
    keep = np.unique(np.minimum(keep, n - 1))
    return x[keep], y[keep]


def save_figure(fig, path, dpi=120) -> None:
    """Lay ``fig`` out (tight_layout) and write it to ``path`` atomically."""
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=dpi)


def _band(f):
    return f"{f[0]:g}-{f[-1]:g} Hz"


def _concepts_named(keys):
    order = ("c1_torque", "c1_force", "c2", "c3", "c4")
    nums = sorted({c[1] for c in keys if c in order})
    return "concept " + nums[0] if len(nums) == 1 else "concepts " + ", ".join(nums)


def study_figures(study, piezo=None) -> dict:
    """Figs. 8, 9, 10, 11 and 13 analogues as matplotlib Figures {file name: Figure} (not saved).
    ``piezo``: the stack's PiezoParams (its v_max_v/2 and stroke_m are drawn on Fig. 11)."""
    from avc.studies.frequency import TORQUE_CONCEPTS, db
    from plant.piezo import PiezoParams

    piezo = piezo or PiezoParams()
    f = study.f_hz
    w = 2 * np.pi * f
    band = _band(f)
    te_um = study.te_m * 1e6
    figs = {}
    var = f"{study.variant}-coordinate variant" if study.variant == "single" else "reaction variant"

    fig, ax = subplots(figsize=(8, 4))
    ax.semilogy(f, np.abs(study.mesh_force_n), "k", label=f"|F_mesh|, {te_um:g} um TE (peak)")
    ax.set_xlabel("mesh frequency [Hz]")
    ax.set_ylabel("dynamic mesh force, peak [N]")
    ax.set_title(f"Fig. 8 analogue: dynamic mesh force (Eq. 10), {band},\nno control (common to all concepts)",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax)
    figs["fig08_mesh_force.png"] = fig

    # Fig. 9: one unit per axis. Torque concepts per unit equivalent force T/R_g (x R_g), like Fig. 10;
    # the TE response (an acceleration, not a transfer function) on its own axis.
    fig, (ax, ax2) = subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for c, h in study.h_hr.items():
        col, ls, lab = STYLE[c]
        scale = study.gear_radius_m if c in TORQUE_CONCEPTS else 1.0
        ax.plot(f, db(w ** 2 * h * scale), color=col, ls=ls, label=lab)
    ax.set_ylabel("housing accel. per unit force,\npeak [dB re 1 (m/s^2)/N]", fontsize=9)
    ax.set_title(f"Fig. 9 analogue: housing response per unit actuation, {_concepts_named(study.h_hr)}, "
                 f"{band}\n({var}; torques as the equivalent force T/R_g)", fontsize=9)
    ax2.plot(f, db(study.housing_accel_te["baseline"]), "k-.", lw=2, label=f"{te_um:g} um TE, baseline plant")
    if "c2" in study.housing_accel_te:
        ax2.plot(f, db(study.housing_accel_te["c2"]), "C2:", lw=1.2, label=f"{te_um:g} um TE, concept 2 plant")
    ax2.set_ylabel("housing accel. from TE,\npeak [dB re 1 m/s^2]", fontsize=9)
    ax2.set_xlabel("mesh frequency [Hz]")
    ax2.set_title(f"uncontrolled housing acceleration for {te_um:g} um TE, {band}", fontsize=9)
    for a in (ax, ax2):
        a.grid(True, which="both", alpha=0.3)
        legend_outside(a)
    figs["fig09_housing_response.png"] = fig

    fig, ax = subplots(figsize=(8, 4))
    for c in study.force:
        col, ls, lab = STYLE[c]
        ax.semilogy(f, study.force_n(c), color=col, ls=ls, label=lab)
    for i, x in enumerate(study.crosspoints_hz):
        y = float(np.interp(x, f, study.force_n("c3")))
        ax.axvline(x, color="grey", lw=0.8)
        ax.plot([x], [y], "kD", ms=7, mfc="none", mew=1.5, gid="crosspoint",
                label="3/4 cross-point" if i == 0 else None)
        ax.annotate(f"{x:.0f} Hz", (x, y), textcoords="offset points", xytext=(6, -14), fontsize=8)
    ax.set_xlabel("mesh frequency [Hz]")
    ax.set_ylabel("required actuation force, peak [N]")
    ax.set_title(f"Fig. 10 analogue: required force (Eq. 13), {_concepts_named(study.force)}, {band} ({var})",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax)
    figs["fig10_required_force.png"] = fig

    if study.piezo:
        fig, axes = subplots(4, 1, figsize=(8, 9.5), sharex=True)
        for c, pz in study.piezo.items():
            col, ls, lab = STYLE[c]
            axes[0].semilogy(f, np.abs(pz.voltage_v), color=col, ls=ls, label=lab)
            axes[1].semilogy(f, pz.stroke_m * 1e6, color=col, ls=ls, label=lab)
            axes[2].semilogy(f, np.abs(pz.current_a) * 1e3, color=col, ls=ls, label=lab)
            axes[3].semilogy(f, pz.power_va, color=col, ls=ls, label=lab)
        draw_piezo_limits(axes[0], axes[1], piezo)
        axes[0].set_ylabel("voltage, peak [V]")
        axes[1].set_ylabel("stroke |x_r|, peak [um]")
        axes[2].set_ylabel("current, peak [mA]")
        axes[3].set_ylabel("apparent power\n(peak amplitudes) [VA]")
        axes[3].set_xlabel("mesh frequency [Hz]")
        for a in axes:
            a.grid(True, which="both", alpha=0.3)
        for a in axes[:2]:                     # the lines are the same in every panel; limits on these two
            legend_outside(a)
        axes[0].set_title(f"Fig. 11 analogue: piezo drive (corrected Eq. 17), {_concepts_named(study.piezo)}, "
                          f"{band}", fontsize=10)
        figs["fig11_piezo.png"] = fig

    fig, ax = subplots(figsize=(8, 4))
    ax.plot(f, study.si_db("c1_force"), "k", label="concepts 1, 3, 4 (baseline plant)")
    if "c2" in study.h_hte:
        ax.plot(f, study.si_db("c2"), "C2-.", label="concept 2 (76-DOF plant)")
    ax.set_xlabel("mesh frequency [Hz]")
    ax.set_ylabel("SI = housing displacement per unit TE,\nratio of peak amplitudes [dB re 1 m/m]", fontsize=9)
    ax.set_title(f"Fig. 13 analogue: sensitivity index 20 log10 |H_hTE| (Eq. 22), "
                 f"{'concepts 1-4' if 'c2' in study.h_hte else 'concepts 1, 3, 4'}, {band}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax)
    figs["fig13_sensitivity_index.png"] = fig
    return figs


def draw_piezo_limits(ax_v, ax_x, piezo):
    """The stack's limits: dynamic voltage +-v_max/2 about the bias, and its free stroke."""
    v = piezo.v_max_v / 2
    ax_v.axhline(v, color="k", ls="--", lw=1.0, gid="voltage_limit",
                 label=f"limit +-{v:g} V\n(0-{piezo.v_max_v:g} V range)")
    if ax_x is not None:
        ax_x.axhline(piezo.stroke_m * 1e6, color="k", ls="--", lw=1.0, gid="stroke_limit",
                     label=f"limit {piezo.stroke_m * 1e6:g} um\n(free stroke)")


def study_plots(study, out_dir, piezo=None) -> list:
    """Figs. 8, 9, 10, 11 and 13 analogues as PNGs; returns the written paths."""
    paths = []
    for name, fig in study_figures(study, piezo).items():
        p = Path(out_dir) / name
        save_figure(fig, p)
        paths.append(p)
    return paths


def parametric_figure(rows):
    """Fig. 14 analogue: required forces of every parametric case, one panel each (a Figure, not saved)."""
    n = len(rows)
    fig, axes = subplots(n, 1, figsize=(8.5, 2.6 * n), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, row in zip(axes, rows):
        st = row["_study"]
        for c in st.force:
            col, ls, lab = STYLE[c]
            ax.semilogy(st.f_hz, st.force_n(c), color=col, ls=ls, label=lab)
        for i, x in enumerate(st.crosspoints_hz):
            ax.axvline(x, color="grey", lw=0.8)
            ax.plot([x], [float(np.interp(x, st.f_hz, st.force_n("c3")))], "kD", ms=6, mfc="none", gid="crosspoint",
                    label="3/4 cross-point" if i == 0 else None)
        ax.set_ylabel("force, peak [N]")
        ax.set_title(f"d = {row['shaft_diameter_mm']:g} mm, K_b x {row['bearing_stiffness_scale']:g}: "
                     f"{_concepts_named(st.force)}, {_band(st.f_hz)}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        legend_outside(ax, fontsize=7)
    axes[-1].set_xlabel("mesh frequency [Hz]")
    fig.suptitle("Fig. 14 analogue: parametric study, required force (Eq. 13)", fontsize=10)
    return fig


def parametric_plot(rows, out_dir) -> Path:
    """Fig. 14 analogue as fig14_parametric.png in ``out_dir``."""
    p = Path(out_dir) / "fig14_parametric.png"
    save_figure(parametric_figure(rows), p, dpi=110)
    return p


def combine_plot(res, path) -> Path:
    """Forces of a combination, their sum and the best single concept; stack powers (avc.studies.combine)."""
    f = res.f_hz
    st = res.stack_names
    n_ax = 2 if st else 1
    fig, axes = subplots(n_ax, 1, figsize=(9, 3.6 * n_ax), sharex=True, squeeze=False)
    ax = axes[0, 0]
    for j, c in enumerate(res.concepts):
        col, ls, lab = STYLE[c]
        ax.semilogy(f, np.abs(res.force_n[:, j]), color=col, ls=ls, label=f"{lab}, combined")
    ax.semilogy(f, res.sum_force_n, "k-", lw=1.6, label="sum |F_j|, combined")
    ax.semilogy(f, res.best_single_force_n, color="grey", ls="--", lw=1.6, label="best single concept alone")
    ax.set_ylabel("force amplitude, peak [N]")
    ax.set_title(f"concepts {'+'.join(res.concepts)} cancelling the housing response ({res.te_m * 1e6:g} um TE), "
                 f"{_band(f)}; effort: {res.effort}", fontsize=10)
    if st:
        ax = axes[1, 0]
        for c in st:
            col, ls, lab = STYLE[c]
            ax.semilogy(f, res.stacks[c]["power_va"], color=col, ls=ls, label=f"{lab}, combined")
        ax.semilogy(f, res.sum_power_va, "k-", lw=1.6, label="sum W_j, combined")
        ax.semilogy(f, res.best_single_power_va, color="grey", ls="--", lw=1.6,
                    label="best single stack alone")
        ax.set_ylabel("apparent power (Eq. 19,\npeak amplitudes) [VA]")
    axes[-1, 0].set_xlabel("mesh frequency [Hz]")
    for a in axes[:, 0]:
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    path = Path(path)
    atomic_savefig(fig, path, dpi=120)
    return path
