"""Files and figure of ``avc paths``: paths.json and paths.png (the primary and secondary paths of a
concept, continuous and sampled, and their impulse responses), written together or not at all."""
from __future__ import annotations

import numpy as np

from avc.io import atomic_dir, atomic_savefig, atomic_write_json
from avc.report.plots import STYLE, fit_layout, legend_outside, subplots


def paths_figure(res):
    """paths.png as a Figure: |P|, |S| and the phase of S against frequency (continuous receptance and
    the sampled loop path of each actuator), then the impulse responses of P and S."""
    fig, axes = subplots(5, 1, figsize=(8.5, 12.0))
    ax_p, ax_s, ax_ph, ax_ip, ax_is = axes
    f = res.f_hz
    ax_p.plot(f, 20 * np.log10(np.abs(res.primary_continuous)), "k", label="TE -> sensor,\ncontinuous tone")
    ax_p.set(xlabel="frequency [Hz]", ylabel="primary path, peak\n[dB re 1 (m/s^2)/m]")
    for j, a in enumerate(res.actuators):
        col = STYLE.get(a, (f"C{j}",))[0]
        unit = res.input_units[a]
        ax_s.plot(f, 20 * np.log10(np.abs(res.secondary_continuous[:, j])), color=col, ls="-",
                  label=f"{a}, continuous\nreceptance")
        ax_s.plot(f, 20 * np.log10(np.abs(res.secondary_sampled[:, j])), color=col, ls="--",
                  label=f"{a}, sampled (ZOH,\n{res.delay_samples} sample delay)")
        ax_ph.plot(f, np.degrees(np.unwrap(np.angle(res.secondary_continuous[:, j]))), color=col, ls="-",
                   label=f"{a}, continuous")
        ax_ph.plot(f, np.degrees(np.unwrap(np.angle(res.secondary_sampled[:, j]))), color=col, ls="--",
                   label=f"{a}, sampled")
        ax_is.plot(res.t_s * 1e3, res.secondary_impulse[:, j], color=col, lw=0.8, label=f"{a} [(m/s^2)/{unit}]")
    units = sorted(set(res.input_units[a] for a in res.actuators))
    ax_s.set(xlabel="frequency [Hz]", ylabel=f"secondary path, peak\n[dB re 1 (m/s^2)/{' or '.join(units)}]")
    ax_ph.set(xlabel="frequency [Hz]", ylabel="secondary path\nphase [deg]")
    ax_ip.plot(res.t_s * 1e3, res.primary_impulse, "k", lw=0.8, label="TE pulse held\none sample")
    ax_ip.set(xlabel="time [ms]", ylabel="primary impulse\nresponse [(m/s^2)/m]")
    ax_is.set(xlabel="time [ms]", ylabel="secondary impulse\nresponse [(m/s^2)/unit]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        legend_outside(ax, fontsize=7)
    ax_p.set_title(f"Paths of concept {res.concept} to the {res.sensor} sensor (acceleration), fs = "
                   f"{res.fs_hz:g} Hz, {res.f_hz[0]:g}-{res.f_hz[-1]:g} Hz", fontsize=9)
    return fig


def write_paths_report(out_dir, res) -> list:
    """paths.json (:meth:`PathResponses.to_dict`) and paths.png into ``out_dir``; returns the names."""
    with atomic_dir(out_dir) as d:
        atomic_write_json(d / "paths.json", res.to_dict())
        fig = paths_figure(res)
        fit_layout(fig, 110)
        atomic_savefig(fig, d / "paths.png", dpi=110)
        return sorted(p.name for p in d.iterdir())
