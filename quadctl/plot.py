"""Matplotlib figures (matplotlib is imported lazily, inside the functions)."""

from __future__ import annotations

import math

import numpy as np

from . import _validate as _v
from . import channels as _channels

__all__ = ["plot_response", "CHANNEL_LABELS"]

CHANNEL_LABELS: dict[str, tuple[str, str]] = {
    c.state: (c.title, c.display_unit) for c in _channels.CHANNELS}
"""State name -> (axis title, display unit), from :data:`quadctl.channels.CHANNELS`."""


def plot_response(results, channels=None, axes=None, *, reference=True, title=None,
                  layout="grid", styles=None, marks=None):
    """Plot controlled channels of several runs, one panel per channel.

    Diverged runs are drawn up to their divergence and marked with a cross
    and "unstable (t = ...)" in the legend.  An event of a run (a crash:
    "saturated and falling") is marked with a triangle on its curve in every
    panel, labelled in the altitude panel (the first panel without one) and
    named in the legend (several runs with the same event share one label).

    Parameters
    ----------
    results : dict
        Label -> :class:`~quadctl.SimulationResult`.
    channels : sequence of str, optional
        Channel names, states or aliases (:func:`quadctl.channels.channel`);
        default the four of the thesis (roll, pitch, yaw, altitude).
    axes : sequence of matplotlib Axes, optional
        One per channel; created if omitted.
    reference : bool
        Draw the reference of the longest run (the first of equally long
        ones) as a dotted line.
    title : str, optional
        Figure title.
    layout : {"grid", "column"}
        2 x 2 grid or one column.
    styles : dict, optional
        Label -> dict of matplotlib line keyword arguments.
    marks : dict, optional
        Label -> ``(t, text)``: an event of that run at time ``t`` [s]
        (e.g. ``(0.11, "saturated and falling")``), drawn as described above.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import quadctl as qc
    >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0))
    >>> fig = plot_response({"APSO PID": r})
    >>> len(fig.axes)
    4
    """
    import matplotlib.pyplot as plt

    if not isinstance(results, dict) or not results:
        raise ValueError("results must be a non-empty dict label -> SimulationResult")
    for label, r in results.items():
        if not all(hasattr(r, a) for a in ("t", "diverged", "reference", "__getitem__")):
            raise TypeError(f"results[{label!r}] must be a SimulationResult, got "
                            f"{type(r).__name__}")
    _v.choice(layout, "layout", ("grid", "column"))
    chans = _channels.channels(channels or None)
    styles = _v.mapping_keys(styles or {}, "styles", list(results))
    marks = _v.mapping_keys(marks or {}, "marks", list(results))
    for label, m in marks.items():
        if not (isinstance(m, tuple) and len(m) == 2 and isinstance(m[1], str)
                and isinstance(m[0], (int, float)) and math.isfinite(m[0])):
            raise TypeError(f"marks[{label!r}] must be a tuple (t, text) with a finite time "
                            f"and a str, got {m!r}")
    if axes is None:
        n = len(chans)
        if layout == "grid" and n > 1:
            rows = math.ceil(n / 2)
            fig, ax = plt.subplots(rows, 2, figsize=(11, 3.4 * rows), squeeze=False)
            axes = list(ax.ravel())[:n]
            for extra in list(ax.ravel())[n:]:
                extra.set_visible(False)
        else:
            fig, ax = plt.subplots(n, 1, figsize=(8, 2.8 * n), squeeze=False, sharex=True)
            axes = list(ax.ravel())
    else:
        axes = list(np.ravel(np.asarray(axes, dtype=object)))
        if len(axes) != len(chans):
            raise ValueError(f"axes: {len(axes)} given for {len(chans)} channels "
                             f"({', '.join(c.name for c in chans)}); pass one per channel")
        fig = axes[0].figure
    text_panel = next((k for k, ch in enumerate(chans) if ch.state == "z"), 0)
    events = {}   # event text -> (t, x, y, colour) of each run's mark in the text panel
    for k, (ch, ax) in enumerate(zip(chans, axes)):
        c, name, unit, scale = ch.state, ch.title, ch.display_unit, ch.scale
        for i, (label, r) in enumerate(results.items()):
            lab = label
            if r.diverged:
                td = getattr(r, "t_diverged", None)
                lab = f"{label}: unstable" + ("" if td is None else f" (t = {td:.2f} s)")
            elif label in marks:
                lab = f"{label}: {marks[label][1]} (t = {marks[label][0]:.2f} s)"
            kw = dict(lw=1.4)
            kw.update(styles.get(label, {}))
            if r.diverged:
                kw.setdefault("ls", "--")
            line, = ax.plot(r.t, r[c] * scale, label=lab, **kw)
            if r.diverged and len(r.t):  # a run may have no good sample at all
                ax.plot(r.t[-1], r[c][-1] * scale, "x", ms=9, mew=2, color=line.get_color())
            if label in marks and len(r.t):
                tm, text = marks[label]
                j = min(int(np.searchsorted(r.t, tm)), len(r.t) - 1)
                ym = float(r[c][j] * scale)
                ax.plot(r.t[j], ym, "v", ms=10, mec="k", color=line.get_color(), zorder=5)
                if k == text_panel:
                    events.setdefault(text, []).append((tm, r.t[j], ym, line.get_color()))
        for text, evs in events.items():  # one label per kind of event, at its first one
            tm, tx, ym, color = min(evs, key=lambda e: e[0])
            if len(evs) > 1:
                color = "k"
                last = f"{max(e[0] for e in evs):.2f}"
                span = f"{tm:.2f}" + ("" if last == f"{tm:.2f}" else f"-{last}")
                text = f"{text}: {len(evs)} runs\nfrom t = {span} s"
            else:
                text = f"{text}\nfrom t = {tm:.2f} s"
            ax.annotate(text, (tx, ym), xytext=(24, -18), textcoords="offset points",
                        fontsize=8, va="top", color=color,
                        bbox=dict(boxstyle="round", fc="white", ec=color, alpha=0.9),
                        arrowprops=dict(arrowstyle="-", color=color))
        events = {}
        if reference:
            # the longest run's reference (a diverged first run may have stopped at once)
            r0 = max(results.values(), key=lambda r: len(r.t))
            ax.plot(r0.t, r0.reference(c) * scale, ":", color="k", lw=1, label="reference")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
