"""Files and figures of ``avc fxlms`` (one closed-loop run) and ``avc noise`` (the SNR sweep): the
JSON, the time histories (npz) and the PNGs, every folder written atomically. Takes what
:func:`avc.studies.fxlms.fxlms_case` and :func:`avc.studies.fxlms.noise_sweep` return; computes
nothing but the spectra it draws."""
from __future__ import annotations

import numpy as np

from avc.io import atomic_dir, atomic_savefig, atomic_savemat, atomic_savez, atomic_write_json
from avc.report.plots import STYLE, legend_outside, subplots
from avc.report.spectrum import welch_psd


def write_fxlms_report(out_dir, js, r, time_series=None) -> list:
    """fxlms.json, fxlms.npz (the run's decimated histories), fxlms.mat (``time_series``, every sample:
    :class:`avc.studies.fxlms.FxLMSTimeSeries`) and the figures of :func:`fxlms_figures` into
    ``out_dir``: all of them appear whole, or none. Returns the file names."""
    with atomic_dir(out_dir) as d:
        atomic_write_json(d / "fxlms.json", js)
        atomic_savez(d / "fxlms.npz", **r.histories())
        if time_series is not None:
            atomic_savemat(d / "fxlms.mat", time_series.to_mat_dict())
        for name, fig in fxlms_figures(js, r).items():
            fig.tight_layout()
            atomic_savefig(fig, d / name, dpi=110)
        return sorted(p.name for p in d.iterdir())


def write_noise_report(out_dir, js) -> list:
    """noise.json and noise.png (:func:`noise_figure`) into ``out_dir``, together or neither."""
    with atomic_dir(out_dir) as d:
        atomic_write_json(d / "noise.json", js)
        fig = noise_figure(js)
        fig.tight_layout()
        atomic_savefig(fig, d / "noise.png", dpi=110)
        return sorted(p.name for p in d.iterdir())


def fxlms_figures(js, r) -> dict:
    """learning_curve.png, signals.png and spectra.png of one run as Figures {file name: Figure}."""
    name = " + ".join(STYLE.get(c, (None, None, c))[2] for c in js["concept"].split("+"))
    f_txt = f"mesh {js['mesh_hz']:.4g} Hz" + (f" to {js['mesh_hz_end']:.4g} Hz" if js.get("mesh_hz_end") else "")
    what = f"{name}, {f_txt}, {js['form']} FxLMS"
    parts = js["concept"].split("+")
    torques = [c in ("c1_torque", "c2") for c in parts]
    unit = "N m" if all(torques) else "N, N m for torques" if any(torques) else "N"
    figs = {}
    fig, ax = subplots(figsize=(8.5, 4))
    ax.plot(r.lc_t_s, r.lc_db_uncontrolled, color="grey", label="uncontrolled\n(same sensor noise)")
    ax.plot(r.lc_t_s, r.lc_db, color="C0", label="controlled")
    ax.set(xlabel="time [s]", ylabel="measured error, mean square (rms^2)\n[dB re 1 (m/s^2)^2]")
    ax.set_title(f"Learning curve: {what}\n{r.verdict[:110]}", fontsize=8)
    legend_outside(ax)
    ax.grid(True)
    figs["learning_curve.png"] = fig
    fig, (a1, a2) = subplots(2, 1, figsize=(8.5, 6), sharex=True)
    sensors = [s["sensor"] for s in js["sensors"]] if js.get("sensors") else ["housing"]
    for k, name_k in enumerate(sensors):      # one colour and legend entry per error sensor
        a1.plot(r.t_dec_s, r.e_dec[:, k], lw=0.6, color=f"C{k}", label=name_k)
    a1.set(ylabel="error sensor acceleration,\ninstantaneous [m/s^2]")
    actuators = [a["concept"] for a in js["actuators"]] if js.get("actuators") else [js["concept"]]
    for j, c in enumerate(actuators):         # one colour and legend entry per actuator
        u = "N m" if c in ("c1_torque", "c2") else "N"
        a2.plot(r.t_dec_s, r.f_dec[:, j], lw=0.6, color=STYLE.get(c, (f"C{j}",))[0], label=f"{c} [{u}]")
    a2.set(xlabel="time [s]", ylabel=f"actuator command,\ninstantaneous [{unit}]")
    a1.set_title(f"Time histories (decimated): {what}", fontsize=9)
    for a in (a1, a2):
        a.grid(True)
        legend_outside(a)
    figs["signals.png"] = fig
    fig, ax = subplots(figsize=(8.5, 4))
    n = min(len(r.tail_e), 4096)
    f, p0 = welch_psd(r.tail_e_uncontrolled_measured[:, 0], r.fs_hz, n)
    _, p1 = welch_psd(r.tail_e_measured[:, 0], r.fs_hz, n)
    pos = f > 0                               # log frequency axis: the mesh line stands clear of the band
    ax.semilogx(f[pos], 10 * np.log10(np.maximum(p0[pos], 1e-300)), color="grey",
                label="uncontrolled\n(same sensor noise)")
    ax.semilogx(f[pos], 10 * np.log10(np.maximum(p1[pos], 1e-300)), color="C0", label="controlled")
    ax.set(xlabel="frequency [Hz]", ylabel="PSD (rms^2/Hz)\n[dB re 1 (m/s^2)^2/Hz]")
    ax.set_title(f"Measured housing acceleration, steady tail ({r.residual_floor} floor):\n{what}", fontsize=9)
    legend_outside(ax)
    ax.grid(True)
    figs["spectra.png"] = fig
    return figs


def noise_figure(js):
    """noise.png: one panel per noise source; simulated, Eq. 21 and loop prediction distinguishable
    (the Eq. 21 lines of the two sources nearly coincide, as do sensor Eq. 21 and loop)."""

    fig, axes = subplots(1, 2, figsize=(10, 4.2), sharey=True)
    styles = (("residual_db", "simulated", dict(color="k", ls="-", marker="o", ms=6)),
              ("eq21_db", "Eq. 21 per bin", dict(color="C1", ls="--", marker="s", ms=10, mfc="none", mew=1.5)),
              ("loop_db", "loop prediction", dict(color="C0", ls=":", marker="x", ms=8, mew=1.5)))
    for ax, which in zip(axes, ("reference", "sensor")):
        rr = [r for r in js["rows"] if r["noise"] == which]
        for key, lab, kw in styles:
            pts = [(r["snr_db"], r[key]) for r in rr if r[key] is not None]
            if pts:
                ax.plot(*zip(*pts), label=lab, **kw)
        ax.set_title(f"{which} noise", fontsize=9)
        ax.set_xlabel(f"{which} SNR [dB]")
        ax.grid(True)
    axes[0].set_ylabel("mesh-line residual, peak\n[dB re 1 m/s^2]")
    legend_outside(axes[1])
    name = STYLE.get(js["concept"], (None, None, js["concept"]))[2]
    fig.suptitle(f"Noise sweep: {name}, mesh {js['mesh_hz']:.4g} Hz, {js['form']} FxLMS, "
                 f"{js['seeds']} seed(s) per SNR", fontsize=10)
    return fig
