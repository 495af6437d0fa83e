"""plot_convergence: optimizer and tuning results, labels that say what the cost is,
and a layout that clips nothing.

Oracles: the plotted data are the results' own histories (``history.best`` against
the iteration or ``history.nfev``); "not clipped" is the rendered bounding box of every
label inside the figure's.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import quadctl as qc  # noqa: E402
from quadctl.optimize import apso, plot_convergence, pso  # noqa: E402


def sphere(x):
    return float(np.sum(np.asarray(x) ** 2)) + 1.0


@pytest.fixture(scope="module")
def runs():
    return {"pso": pso(sphere, [(-5, 5)] * 2, popsize=6, maxiter=15, rng=0),
            "apso": apso(sphere, [(-5, 5)] * 2, popsize=6, maxiter=15, rng=0)}


@pytest.fixture(scope="module")
def tunings():
    space = {"roll_kp": (1, 100), "roll_kd": (1, 50)}
    kw = dict(method="pso", popsize=4, maxiter=2, rng=1)
    return {"1 s": qc.tune(qc.PID(), space, qc.Scenario.tilt(15, t_final=1.0), **kw),
            "1.5 s": qc.tune(qc.PID(), space, qc.Scenario.tilt(15, t_final=1.5), **kw)}


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def test_optimizer_results_plot_their_histories(runs):
    ax = plot_convergence(runs)
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["pso", "apso"]
    for ln, res in zip(lines, runs.values()):
        np.testing.assert_array_equal(ln.get_ydata(), res.history.best)
        np.testing.assert_array_equal(ln.get_xdata(), np.arange(len(res.history.best)))
    assert ax.get_yscale() == "log" and ax.get_ylabel() == "best cost"
    ax = plot_convergence(runs, xaxis="nfev")
    np.testing.assert_array_equal(ax.get_lines()[0].get_xdata(), runs["pso"].history.nfev)
    assert ax.get_xlabel() == "cost evaluations"


def test_a_single_result_is_accepted(runs):
    ax = plot_convergence(runs["pso"])
    assert [ln.get_label() for ln in ax.get_lines()] == ["pso"]     # its method


def test_tuning_result_alone_and_in_a_dict(tunings):
    res = tunings["1 s"]
    ax = plot_convergence(res)
    line, = ax.get_lines()
    assert line.get_label() == res.method == "pso"
    np.testing.assert_array_equal(line.get_ydata(), res.history.best)
    # the cost axis names the cost and its horizon
    assert ax.get_ylabel() == "best cost: eq 5.1 (integrated) over 1 s"
    # several tunings over different horizons: their costs are not comparable, and the
    # axis does not claim one horizon
    ax = plot_convergence(tunings)
    assert [ln.get_label() for ln in ax.get_lines()] == ["1 s", "1.5 s"]
    assert ax.get_ylabel() == "best cost"
    assert plot_convergence(tunings, ylabel="J").get_ylabel() == "J"


def test_labels_are_not_clipped(runs):
    # a small figure, where matplotlib's default layout cuts the y label and the log
    # ticks off on the left (its tight bbox starts about 30 px left of the figure)
    with plt.rc_context({"figure.figsize": (4.0, 4.0)}):
        ax = plot_convergence(runs, ylabel="best cost: eq 5.1 (integrated) over 10 s")
    fig = ax.figure
    assert fig.get_layout_engine() is not None          # constrained layout
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    # everything the axes draws (tick labels, axis labels, legend), and each axis label
    for b in (ax.get_tightbbox(renderer), ax.xaxis.label.get_window_extent(renderer),
              ax.yaxis.label.get_window_extent(renderer)):
        assert b.x0 >= box.x0 - 0.5 and b.x1 <= box.x1 + 0.5, b
        assert b.y0 >= box.y0 - 0.5 and b.y1 <= box.y1 + 0.5, b


def test_non_positive_costs_use_symlog():
    res = pso(lambda x: float(np.sum(np.asarray(x) ** 2)), [(-1, 1)] * 2, popsize=4, maxiter=3,
              rng=0, x0=np.zeros((1, 2)))
    assert plot_convergence({"zero": res}).get_yscale() == "symlog"


def test_bad_input(runs):
    with pytest.raises(ValueError, match="xaxis"):
        plot_convergence(runs, xaxis="time")
    with pytest.raises(ValueError, match="empty"):
        plot_convergence({})
    with pytest.raises(TypeError, match="history"):
        plot_convergence({"x": object()})
    with pytest.raises(TypeError, match="results must be"):
        plot_convergence([1, 2])
    with pytest.raises(TypeError, match="ylabel"):
        plot_convergence(runs, ylabel=3)
