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
