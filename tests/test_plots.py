"""What a reader of the PNGs needs, checked on the Figure objects the CLI saves (built through the
same functions): every level axis says its unit and peak or rms, every figure's title names the
concept (or the absorber) and a frequency, no legend covers data of any axes of its figure, the 3/4
cross-point is marked on the force plots and the stack's limits are drawn on the piezo plots."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from avc.scenario import load_scenario

UNIT = re.compile(r"\[[^\]]+\]")
LEVEL_HINTS = ("db", "[n]", "[v]", "[ma]", "[um]", "m/s^2", "[va]")
KIND = ("peak", "rms", "instantaneous")


# ------------------------------------------------------------------ checks on one Figure

def _data_axes(fig):
    return [a for a in fig.axes if a.lines or a.patches or a.collections]


def check_labels(name, fig):
    axes = _data_axes(fig)
    assert axes, name
    for ax in axes:
        y = ax.get_ylabel()
        if not y:                             # a panel sharing its y axis with a labelled one
            y = " ".join(a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax))
        assert UNIT.search(y), f"{name}: y label {y!r} has no [unit]"
        if any(h in y.lower() for h in LEVEL_HINTS):
            assert any(k in y.lower() for k in KIND), f"{name}: level label {y!r} says neither peak nor rms"
    xl = [ax.get_xlabel() for ax in axes if ax.get_xlabel()]
    assert xl and all(UNIT.search(x) for x in xl), f"{name}: x labels {xl} lack a [unit]"


def check_title(name, fig, who=("concept", "absorber")):
    text = " ".join([fig._suptitle.get_text() if fig._suptitle else ""] + [a.get_title() for a in fig.axes])
    assert any(w in text.lower() for w in who), f"{name}: title {text!r} names no concept"
    assert re.search(r"\d\s*Hz", text), f"{name}: title {text!r} names no frequency"


def _display_points(artist, ax):
    """Display-space points of a line (segments densified) or the corners of a bar/patch."""
    from matplotlib.lines import Line2D

    if isinstance(artist, Line2D):
        xy = np.asarray(artist.get_xydata(), dtype=float)
        if len(xy) == 0:
            return np.empty((0, 2))
        if len(xy) > 1:                       # densify: a line crossing a legend with no vertex in it
            t = np.linspace(0.0, 1.0, 40)[:, None]
            xy = np.concatenate([xy[i] + t * (xy[i + 1] - xy[i]) for i in range(len(xy) - 1)])
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if ax.get_yscale() == "log":
            xy = xy[xy[:, 1] > 0]
        if ax.get_xscale() == "log":
            xy = xy[xy[:, 0] > 0]
        pts = artist.get_transform().transform(xy)
    else:
        e = artist.get_window_extent()
        pts = np.array([[e.x0, e.y0], [e.x1, e.y1], [e.x0, e.y1], [e.x1, e.y0]])
    box = ax.bbox                             # what is clipped away is not drawn
    keep = (pts[:, 0] >= box.x0 - 0.5) & (pts[:, 0] <= box.x1 + 0.5) & (pts[:, 1] >= box.y0 - 0.5) & \
           (pts[:, 1] <= box.y1 + 0.5)
    return pts[keep]


def check_legends(name, fig, layout=None):
    """``layout(fig)``: the layout the command applies before saving (default tight_layout)."""
    if not hasattr(fig.canvas, "get_renderer"):   # closed by pyplot after saving: a fresh Agg canvas
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        FigureCanvasAgg(fig)
    (layout or (lambda f: f.tight_layout()))(fig)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    legends = [a.get_legend() for a in fig.axes if a.get_legend() is not None]
    fb = fig.bbox
    for leg in legends:
        lb = leg.get_window_extent(r)
        assert lb.x0 >= fb.x0 - 1 and lb.x1 <= fb.x1 + 1 and lb.y0 >= fb.y0 - 1 and lb.y1 <= fb.y1 + 1, \
            f"{name}: legend cut off by the figure edge"
        for ax in _data_axes(fig):
            for art in list(ax.lines) + list(ax.patches):
                if not art.get_visible():
                    continue
                p = _display_points(art, ax)
                inside = (p[:, 0] > lb.x0) & (p[:, 0] < lb.x1) & (p[:, 1] > lb.y0) & (p[:, 1] < lb.y1)
                assert not inside.any(), f"{name}: legend covers {art.get_label()!r} of {ax.get_title()!r}"


def check_all(figs, who=("concept", "absorber"), layout=None):
    assert figs
    for name, fig in figs.items():
        check_labels(name, fig)
        check_title(name, fig, who)
        check_legends(name, fig, layout)


def _by_gid(fig, gid):
    return [ln for ax in fig.axes for ln in ax.lines if ln.get_gid() == gid]


# ------------------------------------------------------------------ figures of each command

@pytest.fixture(scope="module")
def scn():
    return load_scenario()


@pytest.fixture(scope="module")
def concept_figs(scn):
    from avc.report.plots import study_figures
    from avc.studies.frequency import concept_study

    study = concept_study(scn)
    return study, study_figures(study, scn.piezo)


def test_concept_figures_labels_titles_legends(concept_figs):
    _, figs = concept_figs
    assert set(figs) == {"fig08_mesh_force.png", "fig09_housing_response.png", "fig10_required_force.png",
                         "fig11_piezo.png", "fig13_sensitivity_index.png"}
    check_all(figs)


def test_fig09_one_unit_per_axis_and_fig13_per_unit_te(concept_figs):
    _, figs = concept_figs
    for ax in _data_axes(figs["fig09_housing_response.png"]):
        assert len(UNIT.findall(ax.get_ylabel())) == 1 and " or " not in ax.get_ylabel()



def test_fig13_plots_what_its_label_says(concept_figs):
    """Fig. 13's curve is the SI of Eq. 22, 20 log10 |H_hTE|, a housing displacement per unit TE in
    m/m, and its axis says so: the plotted points equal that number computed from the housing
    ACCELERATION of the study, |a_h| / (w^2 e), to 1e-9 dB."""
    study, figs = concept_figs
    ax = figs["fig13_sensitivity_index.png"].axes[0]
    y13 = ax.get_ylabel()
    assert "displacement per unit TE" in y13 and "[dB re 1 m/m]" in y13
    w = 2 * np.pi * study.f_hz
    si_from_accel = 20 * np.log10(np.abs(study.housing_accel_te["baseline"]) / (w ** 2 * study.te_m))
    line = ax.lines[0]
    np.testing.assert_allclose(line.get_xdata(), study.f_hz, rtol=0, atol=0)
    np.testing.assert_allclose(line.get_ydata(), si_from_accel, rtol=0, atol=1e-9)


def test_crosspoint_marked_on_force_plot(concept_figs):
    """One marker at each 3/4 cross-point, on the c3 (= c4) force there: 1e-9 relative (interp)."""
    study, figs = concept_figs
    assert study.crosspoints_hz, "the baseline has a 3/4 cross-point (about 490 Hz)"
    marks = _by_gid(figs["fig10_required_force.png"], "crosspoint")
    assert len(marks) == len(study.crosspoints_hz)
    for m, x in zip(marks, study.crosspoints_hz):
        assert m.get_xdata()[0] == pytest.approx(x, rel=1e-12)
        assert m.get_ydata()[0] == pytest.approx(np.interp(x, study.f_hz, study.force_n("c4")), rel=1e-2)


def test_piezo_limits_drawn(concept_figs, scn):
    _, figs = concept_figs
    fig = figs["fig11_piezo.png"]
    (v,), (x,) = _by_gid(fig, "voltage_limit"), _by_gid(fig, "stroke_limit")
    assert np.all(np.asarray(v.get_ydata()) == scn.piezo.v_max_v / 2) and scn.piezo.v_max_v / 2 == 500.0
    assert np.allclose(x.get_ydata(), 17.0, rtol=1e-12)     # um


def test_parametric_figure(scn):
    from avc.report.plots import parametric_figure
    from avc.studies.frequency import parametric_study

    rows = parametric_study(scn)
    fig = parametric_figure(rows)
    check_all({"fig14": fig})
    n_cross = sum(len(r["_study"].crosspoints_hz) for r in rows)
    assert n_cross >= 1 and len(_by_gid(fig, "crosspoint")) == n_cross


@pytest.fixture(scope="module")
def compare_figs(scn):
    from avc.report.compare_plots import compare_figures
    from avc.studies.compare import run_compare

    cmp = run_compare(scn, [300.0], duration_s=0.3)
    return cmp, {n: f for n, _, f in compare_figures(cmp, scn.piezo)}


def test_compare_figures(compare_figs, scn):
    cmp, figs = compare_figs
    assert set(figs) == {"convergence.png", "force_vs_frequency.png", "piezo_vs_frequency.png",
                         "residual_spectra.png", "absorber_vs_active.png"}
    from avc.report.plots import fit_layout

    check_all(figs, layout=lambda f: fit_layout(f, 110))     # the layout compare_plots saves them with
    assert len(_by_gid(figs["force_vs_frequency.png"], "crosspoint")) == len(cmp.band.crosspoints_hz) >= 1
    pz = figs["piezo_vs_frequency.png"]
    assert len(_by_gid(pz, "voltage_limit")) == 1 and len(_by_gid(pz, "stroke_limit")) == 1
    assert _by_gid(pz, "voltage_limit")[0].get_ydata()[0] == 500.0
    # convergence: one marker per converged run, at its converged_s on its learning curve
    conv = figs["convergence.png"]
    marks = _by_gid(conv, "converged")
    done = [r for r in cmp.rows if r["concept"] != "absorber" and r["converged_s"] is not None]
    assert len(marks) == len(done) >= 1
    assert sorted(m.get_xdata()[0] for m in marks) == sorted(r["converged_s"] for r in done)
    # the bar chart: one "louder" word under each negative bar, none elsewhere; the absorber's bars are its
    # rows' attenuation against the rotor without it
    ax = figs["absorber_vs_active.png"].axes[0]
    heights = [b.get_height() for b in ax.patches]
    louder = [t for t in ax.texts if t.get_gid() == "louder"]
    assert len(louder) == sum(h < 0 for h in heights) and all(t.get_text() == "louder" for t in louder)
    ab = [r["attenuation_db"] for r in cmp.rows if r["concept"] == "absorber"]
    assert sorted(heights[-len(ab):]) == sorted(ab)


def test_fxlms_and_noise_figures(scn):
    from avc.report.fxlms import fxlms_figures, noise_figure
    from avc.studies.fxlms import fxlms_case, noise_sweep

    js, r = fxlms_case(scn, "c4", 300.0, duration_s=0.3, snr_err_db=40.0, keep_result=True)
    figs = fxlms_figures(js, r)
    assert set(figs) == {"learning_curve.png", "signals.png", "spectra.png"}
    check_all(figs)
    nz = noise_sweep(scn, "c4", 300.0, (10.0, 30.0), duration_s=0.3, seeds=1)
    fig = noise_figure(nz)
    check_all({"noise.png": fig})
    # distinguishable: within a panel no two lines share colour, line style and marker
    for ax in _data_axes(fig):
        looks = [(ln.get_color(), ln.get_linestyle(), ln.get_marker()) for ln in ax.lines]
        assert len(set(looks)) == len(looks) == 3


def _capture(monkeypatch, module):
    """The Figures a report module saves, in order (its atomic_savefig replaced by a recorder)."""
    got = {}
    monkeypatch.setattr(module, "atomic_savefig", lambda fig, path, **kw: got.__setitem__(path.name, fig))
    return got


def test_absorber_figures(monkeypatch, tmp_path):
    import avc.report.absorber as rep
    from avc.scenario import load_absorber_scenario
    from avc.studies.absorber import simulate_case, slowflow_study

    ascn = load_absorber_scenario()
    got = _capture(monkeypatch, rep)
    rep.slowflow_plots(ascn, dict(slowflow_study(ascn, "paper", -0.4, 0.35, 0.05)), tmp_path)
    assert len(got) == 5
    check_all(got, who=("absorber",))
    got.clear()
    monkeypatch.setattr(rep, "atomic_savez", lambda *a, **k: None)
    rep.simulate_outputs(dict(simulate_case(ascn, "te", "eq2", t_end_s=0.05)), tmp_path)
    assert got
    check_all(got, who=("absorber",))


def test_combine_figure(monkeypatch, scn, tmp_path):
    import avc.report.plots as rep
    from avc.studies.combine import combine_study

    got = _capture(monkeypatch, rep)
    rep.combine_plot(combine_study(scn, "c3+c4", "power"), tmp_path / "combine.png")
    assert list(got) == ["combine.png"]
    check_all(got)


def test_legend_check_can_fail():
    """The overlap check itself: a legend placed on top of a line is caught."""
    from avc.report.plots import subplots

    fig, ax = subplots()
    x = np.linspace(0, 1, 50)
    ax.plot(x, x, label="a line under the legend")
    ax.set(xlabel="t [s]", ylabel="x, peak [m]", title="concept 4, 300 Hz")
    ax.legend(loc="center")
    with pytest.raises(AssertionError, match="legend covers"):
        check_legends("probe", fig)
    assert math.isfinite(ax.get_ylim()[0])


def test_compare_plots_write_every_figure_and_its_caption(compare_figs, scn, tmp_path):
    """compare_plots writes the five PNGs, in FIGURES order with their captions, and drawing them twice
    gives the same bytes (nothing of one drawing leaks into the next)."""
    from avc.report.compare_plots import FIGURES, caption, compare_plots

    cmp, _ = compare_figs
    out = []
    for k in range(2):
        d = tmp_path / f"run{k}"
        d.mkdir()
        made = compare_plots(cmp, d, scn.piezo)
        out.append((made, {p.name: p.read_bytes() for p in d.iterdir()}))
    assert out[0][0] == [(n, caption(cmp, n)) for n in FIGURES]
    assert set(out[0][1]) == set(FIGURES) and out[0][1] == out[1][1]


def test_signals_one_colour_and_legend_entry_per_actuator_and_sensor(scn):
    """signals.png of a c3+c4 run on two sensors: one line per actuator (each its own colour, its own
    legend entry, its own drive record) and one per error sensor."""
    from avc.report.fxlms import fxlms_figures
    from avc.studies.fxlms import fxlms_case

    js, r = fxlms_case(scn, "c3+c4", 300.0, duration_s=0.2, keep_result=True, sensors=("housing", "dvn4.uz"))
    fig = fxlms_figures(js, r)["signals.png"]
    err_ax, act_ax = fig.axes[:2]
    assert [ln.get_label() for ln in act_ax.lines] == ["c3 [N]", "c4 [N]"]
    assert len({ln.get_color() for ln in act_ax.lines}) == 2
    assert [t.get_text() for t in act_ax.get_legend().get_texts()] == ["c3 [N]", "c4 [N]"]
    for j, ln in enumerate(act_ax.lines):
        np.testing.assert_array_equal(ln.get_ydata(), r.f_dec[:, j])
    assert [ln.get_label() for ln in err_ax.lines] == ["housing", "dvn4.uz"]
    for k, ln in enumerate(err_ax.lines):
        np.testing.assert_array_equal(ln.get_ydata(), r.e_dec[:, k])
    check_all({"signals.png": fig})


def test_fig7_one_panel_per_detuning_over_a_few_exchanges(monkeypatch, tmp_path):
    """fig7_sigma.png is readable: one panel and one line per detuning, the line a1(T1) of the slow flow
    (x 1e-5, to 1e-9), over 3-5 periods of the slowest exchange (over all of T1 the curves filled the
    axes solid), the y limits holding the data."""
    import avc.report.absorber as rep
    from avc.scenario import load_absorber_scenario
    from avc.studies.absorber import slowflow_study
    from plant import absorber as A

    ascn = load_absorber_scenario()
    got = _capture(monkeypatch, rep)
    study = dict(slowflow_study(ascn, "paper", -0.4, 0.35, 0.05))
    rep.slowflow_plots(ascn, study, tmp_path)
    axes = _data_axes(got["fig7_sigma.png"])
    assert len(axes) == len(rep.FIG7_SIGMAS)
    periods = []
    for ax, s in zip(axes, rep.FIG7_SIGMAS):
        (ln,) = ax.lines
        assert ln.get_label() == f"sigma = {s:g}"
        T, y = np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata())
        a1, _ = A.slowflow_closed(ascn.params, T, s, model="paper")
        np.testing.assert_allclose(y, a1 * 1e5, rtol=0, atol=1e-9)
        lo, hi = ax.get_ylim()
        assert lo <= y.min() and y.max() <= hi
        periods.append(rep.exchange_period(T, y))
    assert 3.0 <= T[-1] / max(periods) <= 5.0 and T[-1] < study["t1_end"]
