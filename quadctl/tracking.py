"""Trajectory tracking: errors, waypoint arrivals, comparison tables, 3-D figures, animations.

The position error of a run is ``e(t) = p_r(t) - p(t)`` per axis ``x, y,
z`` [m], with ``p_r`` the reference the loop was given (stored in the
result).  :func:`tracking_metrics` reduces it to the RMSE and the largest
error per axis and in space, and, for a waypoint mission, the time each
waypoint is reached within a tolerance; :func:`tracking_table` puts several
runs side by side as a :class:`~quadctl.Table`.  :func:`plot_trajectory_3d`
draws the flown paths in space and :func:`animate` writes an animation
(GIF through Pillow, MP4 where ffmpeg exists).  Matplotlib is imported
inside the functions.

Examples
--------
>>> import numpy as np
>>> import quadctl as qc
>>> from quadctl.controllers.position import PositionController
>>> from quadctl.trajectories import hover
>>> sc = hover((0.0, 0.0, 1.0), 2.0).scenario()
>>> r = qc.simulate(qc.QuadrotorModel(), PositionController(qc.PID()), sc, label="PID")
>>> m = tracking_metrics(r)
>>> m.rmse["x"] < 1e-12, m.max_error_3d < 1e-9      # hover: nothing to track
(True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validate import is_int, is_real
from . import channels as _channels
from .tables import Table

__all__ = ["TrackingMetrics", "tracking_error", "tracking_metrics", "tracking_table",
           "feasibility_table", "plot_trajectory_3d", "animate"]

_AXES = tuple(_channels.channel(n) for n in "xyz")
_AXIS_NAMES = tuple(c.state for c in _AXES)


def _results(results) -> dict:
    if hasattr(results, "t") and hasattr(results, "reference"):
        return {results.label or results.controller or "run": results}
    if isinstance(results, dict):
        return dict(results)
    try:
        seq = list(results)
    except TypeError:
        raise TypeError(f"results must be a SimulationResult, a dict of them or a sequence, "
                        f"got {type(results).__name__}") from None
    return {(r.label or f"run {i + 1}"): r for i, r in enumerate(seq)}


def tracking_error(result) -> tuple:
    """Time and the position error ``p_r - p`` of a run.

    Parameters
    ----------
    result : SimulationResult

    Returns
    -------
    t : numpy.ndarray
        Shape ``(n,)`` [s].
    e : numpy.ndarray
        Shape ``(n, 3)``, columns ``x, y, z`` [m].

    Examples
    --------
    >>> import quadctl as qc
    >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario(references={"x": 1.0},
    ...                 x0={"z": 1.0}, t_final=0.5))
    >>> t, e = tracking_error(r)
    >>> e.shape, float(e[0, 0])          # the attitude law alone never moves towards x = 1
    ((501, 3), 1.0)
    """
    e = np.stack([result.reference(c) - result[c] for c in _AXIS_NAMES], axis=1)
    return np.asarray(result.t), e


@dataclass(frozen=True)
class TrackingMetrics:
    """How well a run followed its position reference.

    Attributes
    ----------
    label : str
        The run's label.
    rmse : dict
        Axis (``"x", "y", "z"``) -> root-mean-square error [m] over the
        samples from ``t_from`` on.
    max_error : dict
        Axis -> largest absolute error [m].
    rmse_3d : float
        ``sqrt(mean |e|^2)`` [m] (the three axes together).
    max_error_3d : float
        Largest ``|e|`` [m].
    arrivals : tuple of float
        For each waypoint after the first: the first time [s] from the
        start of its segment at which the vehicle is within ``tolerance`` of
        it (NaN if never); empty without waypoints.
    lateness : tuple of float
        ``arrival - scheduled arrival`` per waypoint [s].
    tolerance : float
        [m].
    t_from : float
        [s].
    diverged : bool
        Whether the run diverged (its metrics then cover the samples it has).
    altitude_source : str
        Who flew the altitude (:attr:`SimulationResult.altitude_source
        <quadctl.simulation.SimulationResult.altitude_source>`): for a
        :class:`~quadctl.controllers.position.PositionController` run
        ``"outer loop"`` or ``"inner law (<class>)"``; empty otherwise.
    """

    label: str
    rmse: dict
    max_error: dict
    rmse_3d: float
    max_error_3d: float
    arrivals: tuple = ()
    lateness: tuple = ()
    tolerance: float = 0.1
    t_from: float = 0.0
    diverged: bool = False
    altitude_source: str = ""


def tracking_metrics(result, trajectory=None, *, tolerance: float = 0.1,
                     t_from: float = 0.0) -> TrackingMetrics:
    """RMSE and largest error per axis, and waypoint arrival times, of one run.

    Parameters
    ----------
    result : SimulationResult
    trajectory : Trajectory, optional
        Gives the waypoints and their scheduled times
        (:attr:`~quadctl.trajectories.Trajectory.waypoints`).
    tolerance : float
        Distance [m] within which a waypoint counts as reached.
    t_from : float
        Errors are averaged from this time on [s] (e.g. after a transient).

    Returns
    -------
    TrackingMetrics

    Raises
    ------
    ValueError
        If ``tolerance`` is not positive or no sample lies after ``t_from``.
    """
    if not (is_real(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be a positive distance [m], got {tolerance!r}")
    tolerance = float(tolerance)
    if not (is_real(t_from) and math.isfinite(t_from)):
        raise ValueError(f"t_from must be a finite time [s], got {t_from!r}")
    from .trajectories import Trajectory

    if isinstance(result, (dict, list, tuple)) or not hasattr(result, "reference"):
        raise TypeError(f"result must be one SimulationResult (tracking_table takes several), "
                        f"got {type(result).__name__}")
    if trajectory is not None and not isinstance(trajectory, Trajectory):
        raise TypeError(f"trajectory must be a Trajectory (e.g. qc.figure_eight()) or None, "
                        f"got {type(trajectory).__name__} {trajectory!r}")
    t, e = tracking_error(result)
    keep = t >= t_from - 1e-12
    if not keep.any():
        raise ValueError(f"no sample at or after t_from = {t_from!r} s (the run ends at "
                         f"t = {t[-1] if len(t) else float('nan'):g} s)")
    ek = e[keep]
    rmse = {a: float(np.sqrt(np.mean(ek[:, i] ** 2))) for i, a in enumerate(_AXIS_NAMES)}
    mx = {a: float(np.max(np.abs(ek[:, i]))) for i, a in enumerate(_AXIS_NAMES)}
    norm = np.linalg.norm(ek, axis=1)
    arrivals, late = [], []
    if trajectory is not None and len(trajectory.waypoints) > 1:
        p = np.stack([result[c] for c in _AXIS_NAMES], axis=1)
        wps = trajectory.waypoints
        for prev, (ts, *w) in zip(wps[:-1], wps[1:]):
            after = t >= prev[0] - 1e-12
            near = np.linalg.norm(p - np.array(w), axis=1) <= tolerance
            hit = np.nonzero(after & near)[0]
            ta = float(t[hit[0]]) if hit.size else math.nan
            arrivals.append(ta)
            late.append(ta - ts)
    return TrackingMetrics(label=result.label or result.controller, rmse=rmse, max_error=mx,
                           rmse_3d=float(np.sqrt(np.mean(norm ** 2))),
                           max_error_3d=float(norm.max()), arrivals=tuple(arrivals),
                           lateness=tuple(late), tolerance=float(tolerance),
                           t_from=float(t_from), diverged=bool(result.diverged),
                           altitude_source=getattr(result, "altitude_source", ""))


def tracking_table(results, trajectory=None, *, tolerance: float = 0.1, t_from: float = 0.0,
                   title: str = "Trajectory tracking", unit: str = "mm"):
    """Several runs' tracking metrics side by side.

    Parameters
    ----------
    results : SimulationResult, dict or sequence
        Label -> result (or results, labelled by their ``label``).
    trajectory : Trajectory, optional
        Adds one column per waypoint: its arrival time.
    tolerance, t_from : float
        As :func:`tracking_metrics`.
    title : str
    unit : {"mm", "m"}
        Unit of the error columns.

    Returns
    -------
    Table
        One row per run: RMSE of ``x, y, z``, 3-D RMSE, largest 3-D error,
        the control activity (:mod:`quadctl.activity`: % of samples with a
        rotor at its limit, and the most sign changes per second of a
        wrench input) and the waypoint arrival times.  A run that
        saturated or chattered is named in the notes, and so is who flew
        the altitude of each position-loop run (``"PID: altitude: outer
        loop sets U1"``, ``"SMC: altitude: inner law (SlidingMode) sets
        U1"``: the ``altitude`` option of
        :class:`~quadctl.controllers.position.PositionController`).

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.controllers.position import PositionController
    >>> from quadctl.trajectories import hover
    >>> sc = hover((0.0, 0.0, 1.0), 1.0).scenario()
    >>> r = qc.simulate(qc.QuadrotorModel(), PositionController(qc.PID()), sc)
    >>> tab = tracking_table({"PID": r})
    >>> tab.header[:3], tab.notes
    (('law', 'RMSE x', 'RMSE y'), ('PID: altitude: outer loop sets U1',))
    """
    scale = {"mm": 1000.0, "m": 1.0}
    if unit not in scale:
        raise ValueError(f"unit must be 'mm' or 'm', got {unit!r}")
    k = scale[unit]
    runs = _results(results)
    from .activity import activity_flags, control_activity

    header = ["law"] + [f"RMSE {a}" for a in _AXIS_NAMES] + ["RMSE 3-D", "max error 3-D",
                                                           "saturated", "sign changes"]
    units = [""] + [unit] * 5 + ["%", "1/s"]
    nwp = len(trajectory.waypoints) - 1 if trajectory is not None else 0
    header += [f"reach wp {i + 2}" for i in range(nwp)]
    units += ["s"] * nwp
    rows, notes = [], []
    for label, r in runs.items():
        source = getattr(r, "altitude_source", "")
        if source:
            notes.append(f"{label}: altitude: {source} sets U1")
        if r.diverged and len(r.t) < 2:   # nothing flown: no error to measure
            rows.append([label] + [f"unstable (t = {r.t_diverged:.3g} s)"] * (7 + nwp))
            notes.append(f"{label}: diverged at t = {r.t_diverged:g} s, before a second "
                         "sample")
            continue
        m = tracking_metrics(r, trajectory, tolerance=tolerance, t_from=t_from)
        if m.diverged:            # the errors up to the divergence are no tracking result
            rows.append([label] + [f"unstable (t = {r.t_diverged:.3g} s)"] * (7 + nwp))
            notes.append(f"{label}: diverged at t = {r.t_diverged:g} s (largest 3-D error "
                         f"before that: {k * m.max_error_3d:.4g} {unit})")
            continue
        act = control_activity(r)
        row = [label] + [k * m.rmse[a] for a in _AXIS_NAMES] + [
            k * m.rmse_3d, k * m.max_error_3d, 100 * act.saturated_fraction,
            max(act.sign_changes_per_second.values())]
        row += list(m.arrivals)
        notes += activity_flags(label, act)
        rows.append(row)
    caption = f"Position error p_r - p from t = {t_from:g} s"
    if nwp:
        caption += f"; waypoints reached within {tolerance:g} m"
    return Table(header, rows, units=units, title=title, caption=caption, notes=notes)


def feasibility_table(feasibility):
    """A trajectory's feasibility check as a Table, one row per segment.

    Thrust and tilt against their limits, then the rotors: the fastest
    rotor speed the thrust and the attitude moments need at once against
    ``omega_max``, and the smallest squared rotor speed (below
    ``omega_min^2``, e.g. negative, is infeasible).

    Parameters
    ----------
    feasibility : Feasibility
        From :meth:`Trajectory.feasibility <quadctl.trajectories.Trajectory.feasibility>`.

    Returns
    -------
    Table

    Examples
    --------
    >>> from quadctl.trajectories import figure_eight
    >>> tab = feasibility_table(figure_eight().feasibility())
    >>> tab.shape, tab.header[-1]
    ((2, 11), 'feasible')
    """
    rows = [[c.segment.name, c.segment.start, c.segment.end, c.thrust, c.thrust_limit,
             math.degrees(c.tilt), math.degrees(c.tilt_limit),
             math.sqrt(max(c.rotor_sq_max, 0.0)), math.sqrt(c.rotor_limits[1]), c.rotor_sq_min,
             c.feasible]
            for c in feasibility.checks]
    return Table(["segment", "from", "to", "thrust", "thrust limit", "tilt", "tilt limit",
                  "rotor speed", "rotor speed limit", "lowest rotor speed^2", "feasible"], rows,
                 units=["", "s", "s", "N", "N", "deg", "deg", "rad/s", "rad/s", "rad^2/s^2", ""],
                 title=f"Feasibility of {feasibility.trajectory}")


_PATH_STYLES = ("-", "--", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 1)))


def _style_paths(ax, runs, trajectory, t_ref):
    for r in list(runs.values())[:1]:
        pr = (np.stack([r.reference(c) for c in _AXIS_NAMES], axis=1) if trajectory is None
              else trajectory(t_ref if t_ref is not None else r.t))
        ax.plot(pr[:, 0], pr[:, 1], pr[:, 2], "k:", lw=1.2, label="reference")
    for i, (label, r) in enumerate(runs.items()):
        # paths that coincide (laws that track alike) stay apart: a wide solid line under
        # narrower dashed ones
        ax.plot(r["x"], r["y"], r["z"], lw=max(0.9, 2.2 - 0.45 * i),
                ls=_PATH_STYLES[i % len(_PATH_STYLES)], label=label)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")


def plot_trajectory_3d(results, trajectory=None, ax=None, *, title=None):
    """The flown paths in space, with the reference.

    Parameters
    ----------
    results : SimulationResult, dict or sequence
        The runs (label -> result).
    trajectory : Trajectory, optional
        Draw the reference from it (default: from the first run's references)
        and mark its waypoints.
    ax : matplotlib 3-D Axes, optional
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.controllers.position import PositionController
    >>> from quadctl.trajectories import hover
    >>> r = qc.simulate(qc.QuadrotorModel(), PositionController(qc.PID()),
    ...                 hover((0, 0, 1), 0.5).scenario(), label="PID")
    >>> fig = plot_trajectory_3d(r)
    >>> len(fig.axes[0].lines)
    2
    """
    import matplotlib.pyplot as plt

    runs = _results(results)
    own = ax is None
    if own:
        fig = plt.figure(figsize=(6.4, 5.6))
        ax = fig.add_axes((0.02, 0.14, 0.96, 0.8), projection="3d")
    else:
        fig = ax.figure
    _style_paths(ax, runs, trajectory, None)
    if trajectory is not None and trajectory.waypoints:
        w = np.array([wp[1:] for wp in trajectory.waypoints])
        ax.scatter(w[:, 0], w[:, 1], w[:, 2], color="k", marker="o", s=18, label="waypoints")
    # below the axes, never over the paths (a 3-D axes has no free corner to find)
    handles, labels = ax.get_legend_handles_labels()
    (fig.legend if own else ax.legend)(handles, labels, loc="lower center", fontsize=8,
                                       ncol=min(4, len(labels)), frameon=False,
                                       **({} if own else {"bbox_to_anchor": (0.5, -0.12)}))
    if title:
        ax.set_title(title)
    return fig


def animate(results, path, trajectory=None, *, fps: int = 20, speed: float = 1.0,
            dpi: int = 80, title=None):
    """An animation of the runs flying: a GIF (Pillow) or an MP4 (ffmpeg).

    Parameters
    ----------
    results : SimulationResult, dict or sequence
    path : str or Path
        Output file; ``.gif`` is written with Pillow, ``.mp4`` with ffmpeg.
    trajectory : Trajectory, optional
        As :func:`plot_trajectory_3d`.
    fps : int
        Frames per second of the file.
    speed : float
        Simulated seconds per second of animation.
    dpi : int
    title : str, optional

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        For another suffix, ``speed`` not positive, ``fps`` or ``dpi`` not a
        positive int.
    IsADirectoryError, FileNotFoundError, PermissionError
        ``path`` a folder, or in a folder that cannot be written: before any
        frame is drawn.
    RuntimeError
        For ``.mp4`` when matplotlib finds no ffmpeg.
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation

    from ._files import writable_file
    from ._validate import real as _real

    speed = _real(speed, "animate: speed", minimum=0.0, strict=True)
    if not (is_int(dpi) and dpi > 0):
        raise ValueError(f"animate: dpi must be a positive int, got {dpi!r}")
    path = writable_file(path, "animate: path")      # before any frame is drawn
    suffix = path.suffix.lower()
    if suffix == ".gif":
        writer = animation.PillowWriter(fps=fps)
    elif suffix == ".mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise RuntimeError("writing an MP4 needs ffmpeg, which matplotlib does not find; "
                               "write a .gif instead")
        writer = animation.FFMpegWriter(fps=fps)
    else:
        raise ValueError(f"path must end in .gif or .mp4, got {path.name!r}")
    if not (is_int(fps) and fps > 0):
        raise ValueError(f"fps must be a positive int, got {fps!r}")
    fps = int(fps)
    runs = _results(results)
    fig = plot_trajectory_3d(runs, trajectory, title=title)
    ax = fig.axes[0]
    t_end = max(float(r.t[-1]) for r in runs.values())
    frames = max(2, int(t_end / speed * fps) + 1)
    times = np.linspace(0.0, t_end, frames)
    dots = {label: ax.plot([], [], [], "o", ms=6, color=line.get_color())[0]
            for label, line in zip(runs, ax.lines[1:])}
    stamp = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)

    def draw(i):
        for label, r in runs.items():
            j = min(int(np.searchsorted(r.t, times[i])), len(r.t) - 1)
            dots[label].set_data_3d([r["x"][j]], [r["y"][j]], [r["z"][j]])
        stamp.set_text(f"t = {times[i]:.1f} s")
        return list(dots.values()) + [stamp]

    try:
        if suffix == ".gif":
            _save_gif(fig, ax, draw, frames, fps, dpi, path)
        else:
            anim = animation.FuncAnimation(fig, draw, frames=frames, interval=1000 / fps,
                                           blit=False)
            anim.save(str(path), writer=writer, dpi=dpi)
    finally:
        plt.close(fig)
    return path


def _save_gif(fig, ax, draw, frames, fps, dpi, path):
    """The GIF's frames by blitting: the paths, axes and legend are drawn once, each frame
    redraws only the moving dots and the clock over that background (a full redraw of
    the 3-D paths per frame is what made a 20 s flight take a minute)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    moving = draw(0)
    for a in moving:
        a.set_animated(True)        # left out of the background
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images, palette = [], None
    for i in range(frames):
        canvas.restore_region(background)
        for a in draw(i):
            ax.draw_artist(a)
        frame = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy())
        if palette is None:         # one palette, of the first frame: the dots are the
            palette = frame.quantize(colors=255, method=Image.Quantize.MEDIANCUT)  # paths'
        images.append(frame.quantize(palette=palette, dither=Image.Dither.NONE))  # colours
    images[0].save(path, save_all=True, append_images=images[1:],
                   duration=round(1000 / fps), loop=0)

