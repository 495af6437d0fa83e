"""Tracking metrics against hand computations, the comparison table, the
3-D figure and the animation."""

import math

import numpy as np
import pytest

import quadctl as qc
from quadctl import tracking
from quadctl.controllers.position import PositionController
from quadctl.trajectories import figure_eight, waypoints


@pytest.fixture(scope="module")
def hold_offset():
    # the attitude law alone holds its place while x is asked to be 1 m away:
    # the x error is exactly 1 m throughout, y and z stay at zero
    sc = qc.Scenario(x0={"z": 1.0}, references={"x": 1.0, "z": 1.0}, t_final=1.0)
    return qc.simulate(qc.QuadrotorModel(), qc.PID(), sc, label="hold")


@pytest.fixture(scope="module")
def mission():
    tr = waypoints([(0, 0, 1), (1, 0, 1), (1, 1, 1.5)], speed=0.8, dwell=1.0)
    # 13 s, past the mission's end: test_position's mission has the same horizon (and,
    # as every waypoint mission, the same structure), so the PID runs share a closed loop
    sc = tr.scenario(t_final=13.0)
    runs = {name: qc.simulate(qc.QuadrotorModel(), PositionController(law), sc, label=name)
            for name, law in (("PID", qc.PID.preset("apso")), ("SMC", qc.SlidingMode()))}
    return tr, runs


def test_metrics_of_a_constant_offset(hold_offset):
    m = tracking.tracking_metrics(hold_offset)
    assert m.rmse["x"] == pytest.approx(1.0, abs=1e-12)
    assert m.max_error["x"] == pytest.approx(1.0, abs=1e-12)
    assert m.rmse["y"] < 1e-12 and m.rmse["z"] < 1e-9
    assert m.rmse_3d == pytest.approx(1.0, abs=1e-9) and m.label == "hold"


def test_metrics_equal_the_definition(mission):
    tr, runs = mission
    r = runs["PID"]
    m = tracking.tracking_metrics(r, t_from=1.0)
    keep = r.t >= 1.0
    for c in "xyz":
        e = r.reference(c)[keep] - r[c][keep]
        assert m.rmse[c] == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-12)
        assert m.max_error[c] == pytest.approx(np.abs(e).max(), rel=1e-12)


def test_waypoint_arrivals(mission):
    tr, runs = mission
    for r in runs.values():
        m = tracking.tracking_metrics(r, tr, tolerance=0.05)
        assert len(m.arrivals) == 2
        for (t_sched, *_), ta, late in zip(tr.waypoints[1:], m.arrivals, m.lateness):
            # reached within 5 cm before its scheduled time plus half a second
            assert np.isfinite(ta) and ta <= t_sched + 0.5
            assert late == pytest.approx(ta - t_sched)
    never = tracking.tracking_metrics(runs["PID"], tr, tolerance=1e-9)
    assert all(math.isnan(a) for a in never.arrivals)


def test_tracking_table(mission):
    tr, runs = mission
    tab = tracking.tracking_table(runs, tr)
    assert tab.header == ("law", "RMSE x", "RMSE y", "RMSE z", "RMSE 3-D", "max error 3-D",
                          "saturated", "sign changes", "reach wp 2", "reach wp 3")
    assert [row[0] for row in tab.rows] == ["PID", "SMC"]
    m = tracking.tracking_metrics(runs["SMC"])
    assert tab.rows[1][1] == pytest.approx(1000 * m.rmse["x"])
    sat = runs["SMC"].saturated.any(axis=1).mean()       # the flags' own fraction
    assert tab.rows[1][6] == pytest.approx(100 * sat)
    assert (sat > 0) == any(n.startswith("SMC: a rotor was at a limit of its speed range") for n in tab.notes)
    assert "| law |" in tab.to_markdown()
    with pytest.raises(ValueError):
        tracking.tracking_table(runs, unit="km")


def test_feasibility_table():
    f = figure_eight(period=2.0).feasibility()
    tab = tracking.feasibility_table(f)
    assert tab.shape == (2, 11)
    assert [row[-1] for row in tab.rows] == [False, False]
    c = f.checks[1]
    assert tab.rows[1][7] == pytest.approx(math.sqrt(c.rotor_sq_max))
    assert tab.rows[1][9] == c.rotor_sq_min


def test_plot_and_animation(mission, tmp_path):
    tr, runs = mission
    fig = tracking.plot_trajectory_3d(runs, tr, title="mission")
    ax = fig.axes[0]
    assert len(ax.lines) == 1 + len(runs)
    # the legend is below the axes, never over the paths; coinciding paths stay apart
    fig.canvas.draw()
    (legend,) = fig.legends
    lb, ab = legend.get_window_extent(), ax.get_window_extent()
    assert lb.y1 <= ab.y0 + 1e-9
    styles = [(line.get_linestyle(), line.get_linewidth()) for line in ax.lines[1:]]
    assert len(set(styles)) == len(styles)
    out = tracking.animate(runs, tmp_path / "mission.gif", tr, fps=2, speed=4.0, dpi=40)
    assert out.read_bytes()[:6] == b"GIF89a"
    from matplotlib import animation

    if animation.writers.is_available("ffmpeg"):
        mp4 = tracking.animate(runs, tmp_path / "mission.mp4", tr, fps=2, speed=4.0, dpi=40)
        assert mp4.stat().st_size > 0
    else:
        with pytest.raises(RuntimeError, match="ffmpeg"):
            tracking.animate(runs, tmp_path / "mission.mp4", tr)
    with pytest.raises(ValueError, match=".gif or .mp4"):
        tracking.animate(runs, tmp_path / "mission.avi", tr)


def test_gif_frames_are_the_full_redraw(mission, tmp_path):
    """Frames blitted over a background drawn once equal matplotlib's full redraw of the
    same scene (the dots at the sample of the frame's time), up to the GIF palette."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    tr, runs = mission
    fps, speed, dpi = 2, 4.0, 40
    out = tracking.animate(runs, tmp_path / "m.gif", tr, fps=fps, speed=speed, dpi=dpi)
    gif = Image.open(out)
    t_end = max(float(r.t[-1]) for r in runs.values())
    frames = max(2, int(t_end / speed * fps) + 1)
    assert gif.n_frames == frames and gif.info["duration"] == 500
    k = frames // 2
    tk = np.linspace(0.0, t_end, frames)[k]
    gif.seek(k)
    got = np.asarray(gif.convert("RGB"), dtype=int)
    fig = tracking.plot_trajectory_3d(runs, tr)
    ax = fig.axes[0]
    for r, line in zip(runs.values(), ax.lines[1:]):
        j = min(int(np.searchsorted(r.t, tk)), len(r.t) - 1)
        ax.plot([r["x"][j]], [r["y"][j]], [r["z"][j]], "o", ms=6, color=line.get_color())
    ax.text2D(0.02, 0.95, f"t = {tk:.1f} s", transform=ax.transAxes)
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    want = np.asarray(canvas.buffer_rgba())[..., :3].astype(int)
    assert got.shape == want.shape
    off = np.abs(got - want).max(axis=2) > 60
    assert off.mean() < 0.01, off.mean()


@pytest.mark.parametrize("kw, exc, words", [
    (dict(speed=0.0), ValueError, "speed"),
    (dict(speed=-2.0), ValueError, "speed"),
    (dict(speed=math.nan), ValueError, "speed"),
    (dict(dpi=0), ValueError, "dpi"),
    (dict(fps=0), ValueError, "fps"),
])
def test_animate_refuses_bad_timing_before_drawing(mission, tmp_path, kw, exc, words):
    tr, runs = mission
    with pytest.raises(exc, match=words):
        tracking.animate(runs, tmp_path / "a.gif", tr, **kw)
    assert not (tmp_path / "a.gif").exists()


def test_animate_refuses_a_folder_for_its_file_before_drawing(mission, tmp_path):
    tr, runs = mission
    (tmp_path / "x.gif").mkdir()
    with pytest.raises(IsADirectoryError, match="animate: path"):
        tracking.animate(runs, tmp_path / "x.gif", tr)


def test_bad_arguments(hold_offset):
    with pytest.raises(ValueError):
        tracking.tracking_metrics(hold_offset, tolerance=0.0)
    with pytest.raises(ValueError):
        tracking.tracking_metrics(hold_offset, t_from=5.0)
    with pytest.raises(TypeError):
        tracking.tracking_table(42)


def test_a_diverged_run_is_unstable_in_the_tracking_table_not_a_number():
    """A run that diverged (here at its first step: roll 1.5 rad turning at 500 rad/s on
    the Euler-angle model) shows "unstable (t = ...)" in every cell, as compare does."""
    tr = qc.hover((0.0, 0.0, 1.0), 1.0)
    ok = qc.simulate(qc.QuadrotorModel(), PositionController(qc.PID()), tr.scenario())
    bad = qc.simulate(qc.QuadrotorModel(attitude="euler"), PositionController(qc.PID()),
                      tr.scenario().replace(x0={"phi": 1.5, "dphi": 500.0, "z": 1.0}))
    assert bad.diverged
    tab = tracking.tracking_table({"ok": ok, "bad": bad}, tr)
    assert all(isinstance(v, float) for v in tab.rows[0][1:])
    assert all(str(v).startswith("unstable (t = ") for v in tab.rows[1][1:])
    assert "unstable" in tab.to_markdown()
