"""The cost of an animation: a GIF of a 20 s flight, blitted against a full redraw per frame.

Not a test; prints one Markdown table.  Two laws fly a 20 s figure-eight
(2 m x 1 m, 8 s period) inside the position loop on the default model;
``quadctl.tracking.animate`` writes their GIF (20 frames per second of
flight, 401 frames, 80 dpi) and is timed against the baseline run in the
same process: matplotlib's own ``FuncAnimation`` with ``PillowWriter``
redrawing the whole 3-D figure for each frame, the way the animation was
written before (and the way a user writes one).  The rows are interleaved
(each round runs both once); the table gives the median and the min over
``--rounds``.

The goal (benchmarks/README.md): the GIF of a 20 s flight in at most 10 s,
at least 5x faster than the full redraw.

Run::

    python benchmarks/bench_animate.py [--rounds 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

from _baseline import loadavg  # noqa: E402


def full_redraw(runs, path, trajectory, fps=20, dpi=80):
    """The baseline: FuncAnimation + PillowWriter, every frame drawn in full."""
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib import animation

    from quadctl.tracking import plot_trajectory_3d

    fig = plot_trajectory_3d(runs, trajectory)
    ax = fig.axes[0]
    t_end = max(float(r.t[-1]) for r in runs.values())
    times = np.linspace(0.0, t_end, int(t_end * fps) + 1)
    dots = [ax.plot([], [], [], "o", ms=6, color=line.get_color())[0] for line in ax.lines[1:]]
    stamp = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)

    def draw(i):
        for d, r in zip(dots, runs.values()):
            j = min(int(np.searchsorted(r.t, times[i])), len(r.t) - 1)
            d.set_data_3d([r["x"][j]], [r["y"][j]], [r["z"][j]])
        stamp.set_text(f"t = {times[i]:.1f} s")
        return [*dots, stamp]

    anim = animation.FuncAnimation(fig, draw, frames=len(times), interval=1000 / fps)
    anim.save(str(path), writer=animation.PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import quadctl as qc
    from quadctl.controllers.position import PositionController
    from quadctl.tracking import animate
    from quadctl.trajectories import figure_eight

    tr = figure_eight(width=2.0, height=1.0, period=8.0)
    sc = tr.scenario(t_final=20.0)
    runs = {n: qc.simulate(qc.QuadrotorModel(), PositionController(c), sc, label=n)
            for n, c in {"PID": qc.PID(), "sliding mode": qc.SlidingMode()}.items()}
    rows = {"(a) FuncAnimation + PillowWriter, full redraw per frame (baseline)": [],
            "(b) `quadctl.tracking.animate`, blitted frames, one palette": []}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(args.rounds):
            for key, fn in zip(rows, (lambda p: full_redraw(runs, p, tr),
                                      lambda p: animate(runs, p, tr))):
                t = time.perf_counter()
                fn(Path(d) / "a.gif")
                rows[key].append(time.perf_counter() - t)
    base = statistics.median(next(iter(rows.values())))
    cpu = platform.processor() or platform.machine()
    print(f"GIF of a 20 s flight, two laws, 401 frames at 80 dpi ({cpu}, Python "
          f"{platform.python_version()}, load {loadavg()})\n")
    print("| row | median (s) | min (s) | ratio to (a) |")
    print("|---|---:|---:|---:|")
    for key, ts in rows.items():
        med = statistics.median(ts)
        print(f"| {key} | {med:.2f} | {min(ts):.2f} | {med / base:.3f} |")


if __name__ == "__main__":
    main()
