"""The digital loop: which law survives a control rate, a delay and real sensors.

Chapter 5 simulates every law continuously on the true state.  A flight
controller samples, computes, holds its command and reads noisy sensors.
:func:`section_digital` flies the three laws as the study reads them (the
thesis's gains, :mod:`quadctl.thesis.readings`) on the default vehicle
(``QuadrotorModel()``: exact rigid body, rotor speeds limited to a
thrust-to-weight ratio of 2) in the loop of :mod:`quadctl.digital`:

* control rates of 1000, 500, 250 and 100 Hz, each with one sample of
  computation delay and a zero-order hold;
* **ideal sensing** (the law reads the true state at its samples) or
  **IMU + position**: the Xsens MTi-1's noise at the control rate, motion
  capture at 100 Hz (1 mm), the EKF of :mod:`quadctl.estimators.ekf`;

on two tasks: the thesis's 15-degree recovery (success: not diverged and
every channel within its 2 % band at the end, as the campaigns count it)
and the 10 s figure-eight under the position loop (its 3-D RMSE), with the
control activity of each run (:mod:`quadctl.activity`).  The continuous,
ideal loop is the first row of each law: the *reality gap* is the distance
from it.  The PID's delay margin (python-control, at hover) is stated next
to the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import channels as _channels
from ..activity import control_activity
from ..campaigns.monte_carlo import _tolerances
from ..controllers.backstepping import Backstepping
from ..controllers.position import PositionController
from ..digital import DigitalLoop
from ..model import QuadrotorModel
from ..scenarios import Scenario
from ..sensors import IMU, PositionSensor, Sensors
from ..simulation import simulate_batch
from ..tables import Table
from ..tracking import tracking_metrics
from ..trajectories import figure_eight
from .beyond import _laws as _beyond_laws
from .study import (Block, Section, StudyConfig, _flown_text, _reading_options,
                    flown_readings)

__all__ = ["section_digital", "RATES", "SENSING", "DigitalBudget", "BUDGETS"]

RATES = (1000, 500, 250, 100)
"""The control rates of the section [Hz]."""

SENSING = ("ideal", "IMU + position")
"""The sensing of the digital rows."""


@dataclass(frozen=True)
class DigitalBudget:
    """What the section flies: the control rates [Hz], the horizon of both tasks [s]
    and the sensings (:data:`SENSING`)."""

    rates: tuple
    t_final: float
    sensing: tuple = SENSING


BUDGETS = {"quick": DigitalBudget((500, 100), 10.0), "full": DigitalBudget(RATES, 10.0)}
"""The quick and the full budget of :func:`section_digital`."""

_IDEAL = "continuous, true state"
"""The first row of each law: the loop of chapter 5."""


def _loop(rate, sensing, seed):
    if sensing == "ideal":
        return DigitalLoop(rate, delay=1)
    sensors = Sensors(imu=IMU(rate=rate), position=PositionSensor.motion_capture(), rng=seed)
    return DigitalLoop(rate, delay=1, sensors=sensors, estimator="ekf")


def _succeeded(r) -> bool:
    """Not diverged, and every attitude and altitude channel ends within its tolerance
    of its reference (the campaigns' rule and code: max(2 % of its change, 0.01))."""
    if r.diverged:
        return False
    chans = _channels.state_names(_channels.ATTITUDE_ALTITUDE)
    y0 = np.array([[r[c][0] for c in chans]])
    yf = np.array([[r.reference(c)[-1] for c in chans]])
    tol, _ = _tolerances(chans, None, 0.02, y0, yf)
    end = np.array([r[c][-1] for c in chans])
    return bool(np.all(np.abs(end - yf[0]) <= tol[0]))


def _row(law, loop_label, rec, eight):
    a = control_activity(rec) if not rec.diverged else None
    ok = _succeeded(rec)
    cells = [law, loop_label,
             "yes" if ok else (f"no: unstable (t = {rec.t_diverged:.3g} s)" if rec.diverged
                               else f"no: off its band at {rec.t[-1]:g} s")]
    if eight.diverged:
        cells.append(f"unstable (t = {eight.t_diverged:.3g} s)")
    else:
        cells.append(1000 * tracking_metrics(eight).rmse_3d)
    if a is None:
        cells += ["—", "—", "—"]
    else:
        cells += [100 * a.saturated_fraction, max(a.sign_changes_per_second.values()),
                  a.peak_rotor_speed]
    return cells, ok


LAWS = ("PID", "Sliding mode", "Backstepping")
"""The laws of the section: the thesis's three, as the study reads them (each adds 18
runs per rate on CasADi's VM; the beyond section's other laws are flown in their own
tests and in :doc:`the digital-loop guide </user_guide/digital_loop>`)."""


def _laws(readings):
    every = _beyond_laws(readings)
    return {law: every[law] for law in LAWS}


def _tasks(readings, seed, budget, law):
    """The law's recovery and figure-eight in every loop: ``[(label, recovery, eight)]``
    with each a ``(model, controller, scenario)`` to simulate."""
    ctrl, _, voltage = _laws(readings)[law]
    model = QuadrotorModel(actuation="voltage" if voltage else "wrench")
    inner, tracking_model = ctrl, model
    if voltage:  # the position loop needs a wrench law: the reading's, at the wrench level
        opts = {**_reading_options(readings)["backstepping"], "level": "wrench"}
        inner, tracking_model = Backstepping(**opts), QuadrotorModel()
    position = PositionController(inner)
    recovery = Scenario.tilt(15, t_final=budget.t_final)
    eight = figure_eight().scenario(t_final=budget.t_final)
    loops = [(_IDEAL, None)] + [(f"{rate} Hz, {sensing}", _loop(rate, sensing, seed))
                                for sensing in budget.sensing for rate in budget.rates]
    return [(label, (model, ctrl, recovery.replace(control=loop)),
             (tracking_model, position, eight.replace(control=loop))) for label, loop in loops]


def _fly_all(runs, workers=None):
    """``simulate`` of each ``(model, controller, scenario)``, in order: the runs of one
    model, law and loop structure (the same loop at several control rates) in one
    :func:`~quadctl.simulate_batch` call, whose threads run them side by side."""
    groups = {}
    for i, (model, ctrl, sc) in enumerate(runs):
        key = (id(model), id(ctrl), sc.structure_key(), sc.n_steps)
        groups.setdefault(key, []).append(i)
    out = [None] * len(runs)
    for idx in groups.values():
        model, ctrl, _ = runs[idx[0]]
        batch = simulate_batch(model, ctrl, [runs[i][2] for i in idx], workers=workers)
        for i, r in zip(idx, batch):
            out[i] = r
    return out


def section_digital(config: StudyConfig | None = None, *, readings=None,
                    progress=None) -> Section:
    """The three laws in the digital loop (see the module docstring).

    Parameters
    ----------
    config : StudyConfig, optional
        ``quick``: :data:`BUDGETS` ``["quick"]`` (500 and 100 Hz); ``seed``
        seeds the sensors.
    readings : Mapping, optional
        As :func:`~quadctl.thesis.beyond.section_beyond`.
    progress : bool or quadctl._progress.Progress, optional

    Returns
    -------
    Section
        Table ``"digital loop"``; findings ``"survives"`` (law -> the rates
        and sensing at which the recovery succeeded) and
        ``"pid_delay_margin"`` [s].
    """
    from .._progress import Progress
    from ..loop import loop_report

    cfg = config or StudyConfig()
    log = Progress.of(progress, "quadctl reproduce")
    budget = BUDGETS["quick" if cfg.quick else "full"]
    laws = _laws(readings)
    rows, survives = [], {law: [] for law in laws}
    for law in laws:
        tasks = _tasks(readings, cfg.seed, budget, law)
        flown = _fly_all([t[1] for t in tasks] + [t[2] for t in tasks], cfg.jobs)
        for (label, _, _), rec, eight in zip(tasks, flown[:len(tasks)], flown[len(tasks):]):
            row, ok = _row(law, label, rec, eight)
            rows.append(row)
            if ok and label != _IDEAL:
                survives[law].append(label)
    for law in laws:
        log.write(f"digital loop: {law} recovers at " + (", ".join(survives[law]) or "none"))
    pid = laws["PID"][0]
    margin = loop_report(pid, QuadrotorModel())["roll"]
    table = Table(
        ["law", "loop", "15° recovery", "figure-eight RMSE 3-D (mm)", "saturated (%)",
         "sign changes (1/s, most of U1..U4)", "peak rotor speed (rad/s)"],
        rows, title="The digital loop: which law survives",
        caption=("The thesis's gains on the default vehicle (exact dynamics, rotor speeds "
                 "limited to thrust-to-weight 2). Digital rows: the control rate shown, one "
                 "sample of computation delay, zero-order hold; ideal: the law reads the true "
                 "state at its samples; IMU + position: the Xsens MTi-1's noise at the control "
                 "rate, motion capture at 100 Hz (1 mm), the EKF. 15° recovery: tilt 15° "
                 f"(roll, pitch, yaw) to level, 3 to 4 m, {budget.t_final:g} s; recovered when "
                 "not diverged "
                 "and every channel ends within max(2 % of its change, 0.01). Figure-eight: "
                 f"{budget.t_final:g} s under the position loop (backstepping at the wrench level there, the "
                 "position loop's input). Activity from the recovery run."),
        fmt=[None, None, None, ".3g", ".3g", ".3g", ".4g"])
    text = (
        "Chapter 5's laws run continuously on the true state. Here each runs as a flight "
        "controller does: at a rate of its own with one sample of computation delay, on the "
        "true state or on an EKF's estimate from an IMU and motion capture. The first row of "
        "each law is the ideal loop; the distance of the others from it is the reality gap. "
        f"The PID's roll loop has a delay margin of {1000 * margin.delay_margin:.1f} ms at "
        f"hover (python-control, crossover {margin.gain_crossover:.3g} rad/s): one sample of "
        f"delay at 100 Hz (10 ms) plus the hold's half sample uses "
        f"{100 * 0.015 / margin.delay_margin:.0f} % of it. A sign-switching law chatters as "
        "soon as it is sampled: the sign changes per second show it even where the response "
        "looks clean. " + _flown_text(flown_readings(readings))
        + " for the recovery, here on the default vehicle's motors (the supply the range of "
        "its rotor-speed limits, not the reading's), and the same law at the wrench level "
        "under the position loop.")
    content = (Block("text", text), Block("table", "digital loop"))
    findings = {"survives": survives, "pid_delay_margin": margin.delay_margin}
    return Section(key="digital", title="The digital loop: which law survives",
                   content=content, tables={"digital loop": table}, findings=findings)
