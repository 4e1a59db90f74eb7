"""The figures of a broadband FIR run (:class:`avc.engine.broadband.BroadbandResult`): the error spectra
before and after control with the Wiener and coherence levels marked, and the attenuation against time.

The levels are drawn as the uncontrolled spectrum lowered by the broadband figure (the Wiener optimum's
and the coherence limit's attenuation over the band): where the controlled spectrum sits relative to
them says whether more time, more taps or a better reference would help.
"""
from __future__ import annotations

import numpy as np

from avc.engine.limits import welch_segment
from avc.report.plots import subplots
from avc.report.spectrum import welch_psd


def broadband_figure(result, sensor: int = 0, error_unit: str = "error unit"):
    """(Figure) two panels for ``sensor``: the Welch PSDs of the uncontrolled and controlled physical error
    over the steady tail [dB re 1 (error_unit)^2/Hz] with the Wiener and coherence levels, and the
    attenuation of the learning-curve blocks against time [dB]: the uncontrolled error against the
    measured one, so sensor noise sets its floor. ``result``: a BroadbandResult or the FxLMSRun holding one."""
    r = getattr(result, "limits", None) or result
    fig, (ax_s, ax_t) = subplots(2, 1, figsize=(7.0, 6.0))
    d, e = np.asarray(r.tail_e_uncontrolled)[:, sensor], np.asarray(r.tail_e)[:, sensor]
    seg = welch_segment(len(d))
    f, p_d = welch_psd(d, r.fs_hz, seg)
    _, p_e = welch_psd(e, r.fs_hz, seg)
    floor = 1e-300
    ax_s.plot(f, 10 * np.log10(np.maximum(p_d, floor)), lw=0.8, label="uncontrolled")
    if not r.diverged:
        ax_s.plot(f, 10 * np.log10(np.maximum(p_e, floor)), lw=0.8,
                  label=f"FxLMS ({r.attenuation_db[0]:.1f} dB)")
    for att, name, style in ((r.wiener_attenuation_db, f"{r.taps}-tap Wiener optimum", "--"),
                             (r.coherence_limit_db, "coherence limit", ":")):
        ax_s.plot(f, 10 * np.log10(np.maximum(p_d, floor)) - att, style, lw=0.8, label=f"{name} ({att:.1f} dB)")
    if r.band_hz is not None:
        ax_s.axvspan(r.band_hz[0], min(r.band_hz[1], r.fs_hz / 2), alpha=0.1, color="k", lw=0)
    ax_s.set_xlabel("frequency [Hz]")
    ax_s.set_ylabel(f"PSD, physical error\n[dB re 1 ({error_unit})²/Hz]")
    ax_s.legend(fontsize=8)
    att_t = np.asarray(r.lc_db_uncontrolled) - np.asarray(r.lc_db)
    ax_t.plot(r.lc_t_s, att_t, lw=0.8)
    ax_t.axhline(r.wiener_attenuation_db, ls="--", lw=0.8, color="k", label="Wiener optimum")
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("attenuation, measured error [dB]\n(sensor noise sets its floor)")
    ax_t.legend(fontsize=8)
    fig.tight_layout()
    return fig


def write_broadband_report(out_dir, js, result, error_unit: str = "error unit") -> list:
    """broadband.json (the scalar figures ``js``) and broadband.png (:func:`broadband_figure` of ``result``)
    into ``out_dir``: both appear whole, or neither. Returns the file names."""
    from avc.io import atomic_dir, atomic_savefig, atomic_write_json

    with atomic_dir(out_dir) as d:
        atomic_write_json(d / "broadband.json", js)
        atomic_savefig(broadband_figure(result, error_unit=error_unit), d / "broadband.png", dpi=110)
        return sorted(p.name for p in d.iterdir())
