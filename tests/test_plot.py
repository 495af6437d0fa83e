"""Tests for quadctl.plot: panels, labels and units follow the channel table."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from quadctl.channels import CHANNELS, channel  # noqa: E402
from quadctl.plot import CHANNEL_LABELS, plot_response  # noqa: E402


class FakeResult:
    """Duck-typed stand-in for a SimulationResult: every state decays from 0.2."""

    def __init__(self, diverged=False):
        self.t = np.linspace(0.0, 2.0, 201)
        self.diverged, self.t_diverged = diverged, 1.5 if diverged else None

    def __getitem__(self, name):
        return 0.2 * np.exp(-self.t)

    def reference(self, name):
        return np.zeros_like(self.t)


def test_labels_come_from_the_channel_table():
    assert set(CHANNEL_LABELS) == {c.state for c in CHANNELS}
    for c in CHANNELS:
        assert CHANNEL_LABELS[c.state] == (c.title, c.display_unit)


def test_panels_titles_and_scaling():
    r = FakeResult()
    fig = plot_response({"run": r}, channels=["roll", "z", "heading"], layout="column")
    try:
        assert len(fig.axes) == 3
        for ax, name in zip(fig.axes, ["roll", "z", "heading"]):
            c = channel(name)
            assert ax.get_ylabel() == f"{c.title} [{c.display_unit}]"
            y = ax.get_lines()[0].get_ydata()
            np.testing.assert_allclose(y, r[c.state] * c.scale)
        # the angle is shown in degrees: 0.2 rad
        assert fig.axes[0].get_lines()[0].get_ydata()[0] == pytest.approx(0.2 * 180 / math.pi)
    finally:
        plt.close(fig)


def test_default_channels_and_diverged_runs():
    fig = plot_response({"ok": FakeResult(), "bad": FakeResult(diverged=True)})
    try:
        visible = [ax for ax in fig.axes if ax.get_visible()]
        assert len(visible) == 4
        labels = [ln.get_label() for ln in visible[0].get_lines()]
        assert any(lab.startswith("bad: unstable (t = 1.50 s)") for lab in labels)
    finally:
        plt.close(fig)


def test_bad_arguments():
    with pytest.raises(ValueError, match="bogus"):
        plot_response({"run": FakeResult()}, channels=["bogus"])
    with pytest.raises(ValueError, match="layout"):
        plot_response({"run": FakeResult()}, layout="spiral")
    with pytest.raises(ValueError, match="non-empty"):
        plot_response({})


def test_a_mark_shows_on_every_panel_with_its_label():
    """A crash ("saturated and falling" at t = 0.55 s) is a triangle on the run's curve in
    every panel, a label in the altitude panel and a legend entry."""
    r = FakeResult()
    fig = plot_response({"ok": FakeResult(), "crash": r},
                        marks={"crash": (0.55, "saturated and falling")})
    try:
        visible = [ax for ax in fig.axes if ax.get_visible()]
        j = int(np.searchsorted(r.t, 0.55))
        for ax in visible:
            tri = [ln for ln in ax.get_lines() if ln.get_marker() == "v"]
            assert len(tri) == 1
            assert tri[0].get_xdata()[0] == pytest.approx(r.t[j])
        z_panel = next(ax for ax in visible if ax.get_ylabel().startswith(channel("z").title))
        texts = [a.get_text() for ax in visible for a in ax.texts]
        assert texts == ["saturated and falling\nfrom t = 0.55 s"]
        assert z_panel.texts and z_panel.texts[0].get_text() == texts[0]
        labels = [ln.get_label() for ln in visible[0].get_lines()]
        assert "crash: saturated and falling (t = 0.55 s)" in labels
    finally:
        plt.close(fig)
    with pytest.raises(TypeError, match=r"marks\['crash'\]"):
        plot_response({"crash": r}, marks={"crash": 0.55})
    with pytest.raises(ValueError, match="marks"):
        plot_response({"crash": r}, marks={"other": (0.5, "x")})


def test_runs_with_the_same_event_share_one_label():
    fig = plot_response({"a": FakeResult(), "b": FakeResult(), "c": FakeResult()},
                        marks={"a": (0.11, "saturated and falling"),
                               "b": (0.114, "saturated and falling"),
                               "c": (0.5, "falling")})
    try:
        texts = sorted(t.get_text() for ax in fig.axes for t in ax.texts)
        assert texts == ["falling\nfrom t = 0.50 s",
                         "saturated and falling: 2 runs\nfrom t = 0.11 s"]
    finally:
        plt.close(fig)
