"""The reading study: every choice the thesis leaves open, scored against its tables.

Chapter 4 prints the three laws but leaves open how they were implemented:
what the PID's output is, its gravity compensation, derivative, form and
error units; which form of the last backstepping step; the sliding-mode
switching function and whether the law ran continuously or sampled.  Chapter
5 leaves open which run each of its table sets follows (sections 5.2 and 5.3
describe a 15-degree run, then a 55-degree one, then give the tables),
whether the disturbances act on it and where (their onsets as stated or the
other section's, their direction, a pulse or a step: :data:`PLACEMENT`), and
for the voltage-driven backstepping the motors' supply (eq 3.24 is unbounded)
and ``A5`` (not published).  Each open choice is a named option (a discrete
*reading*, never a constant fitted to the tables).

**Assumptions** (quadctl's, stated, not fitted): the disturbances' size, 10 %
of the hover thrust (:mod:`quadctl.thesis.scenarios`: -0.638 N on the
altitude, 0.0367 N m on the roll), their pulse length (0.2 s), the filter
coefficient of the PID's filtered derivative (Simulink's default), the unit
``A5`` of the ``a5="unit"`` reading.  This module simulates the thesis's scenarios with the
thesis's gains under every combination of a law's readings, of the law and
of the scenario crossed, and scores each against the published Tables
5.1-5.14 with

* the mean ``|ln(ours / thesis)|`` of the settling and of the rise times,
* the mean ``|ours - thesis|`` of the overshoots in percentage points,
* the mean per-entry distance of the study
  (:func:`distance`, also ``quadctl.thesis.study.distance``; settling, rise and
  overshoot),

and ranks the readings by the last (it is bounded, so one unstable or
unsettled entry cannot dominate).  The first of each ranking is the
reproduction's reading of that law (:func:`chosen`), except that the law as
printed (:data:`AS_PRINTED`) is kept when it scores within :data:`TIE` of
the first: a reading replaces the printed law only when it is clearly closer.

==================  ===================================================================
law                 reading options (:data:`READING_SPACE`)
==================  ===================================================================
``"pid"``           ``loop_output`` + ``b3``, ``gravity``, ``derivative_filter`` +
                    ``filter_start``, ``form``, ``error_units`` (:class:`~quadctl.PID`);
                    the 15-degree run only (section 5.1's two runs both start at 15
                    degrees, and its tables' columns are the nominal 650 g plant)
``"backstepping"``  ``level`` + ``z5`` (:class:`~quadctl.Backstepping`); at the voltage
                    level ``supply`` and ``a5``; ``run``, ``disturbances``; when
                    disturbed, :data:`PLACEMENT`
``"smc"``           ``switching``, ``sampling``, ``error_units``
                    (:class:`~quadctl.SlidingMode`; the sampling is the
                    scenario's ``sample_and_hold``); ``run``, ``disturbances``;
                    when disturbed, :data:`PLACEMENT`
==================  ===================================================================

``derivative="error"`` and ``"measurement"`` give the same command on the
study's scenarios (the references are constant, ``r' = 0``), so the PID
study scores the derivative on the error only (the tests check the
equivalence).

Examples
--------
>>> from quadctl.thesis.readings import AS_PRINTED, readings
>>> len(readings("backstepping")), len(readings("smc"))      # 36 and 48 without the placement
(234, 312)
>>> AS_PRINTED["backstepping"].label
'level=voltage, z5=wrench, supply=unbounded, a5=preset, run=55, disturbances=none'
>>> len(readings("pid")), len(readings("pid", quick=True))
(108, 17)
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ..channels import channel as _channel
from ..model import QuadrotorModel
from ..simulation import simulate, simulate_batch
from ..simulation.runs import simulate_scenarios
from ..stepresponse import stepinfo
from ..tables import Table
from .published import CHANNEL_TABLES
from .scenarios import study_scenario, thesis_model

__all__ = [
    "LAWS", "READING_SPACE", "Reading", "ReadingScore", "AS_PRINTED", "QUADCTL_VARIANTS",
    "readings", "score_reading", "rank_readings", "ranking_table", "fidelity", "law_entries",
    "DisturbanceEstimate", "estimate_disturbances", "PID_COLUMNS", "SCORED_METRICS",
    "SIMULINK_DERIVATIVE_FILTER", "ROLL_PULSE_AT", "TIE", "chosen", "REPRODUCTION",
    "distance", "FLOORS", "SSE_TOL", "SCENARIO_OPTIONS", "RUNS", "PULSE_SIZING",
    "PLACEMENT", "SECTION_ONSETS", "ONSETS", "score_readings",
]

LAWS = ("pid", "backstepping", "smc")
"""The three laws of chapter 4, keys of every per-law mapping here."""

SCORED_METRICS = ("SettlingTime", "RiseTime", "Overshoot")
"""The published metrics that are scored (the steady-state error is "≈ 0" everywhere)."""

PID_COLUMNS = {"Trial and error": "trial_and_error", "Standard PSO": "pso",
               "Adaptive PSO": "apso"}
"""Column of Tables 5.1-5.4 -> the :meth:`quadctl.PID.preset` of its gains (Table 5.5)."""

ROLL_PULSE_AT = 7.0
"""Onset [s] of the roll pulse of section 5.3 (Tables 5.11-5.14)."""

SIMULINK_DERIVATIVE_FILTER = 100.0
"""Filter coefficient ``N`` [rad/s] of the filtered-derivative reading: the
default of Simulink's PID Controller block, the tool the thesis used."""

SCENARIO_OPTIONS = ("run", "disturbances", "supply", "a5", "onsets", "z_sign", "roll_sign",
                    "shape")
"""The reading dimensions of the scenario and plant (not of the law's expression):
which run of the section the tables follow, whether its disturbances act and
where (:data:`PLACEMENT`: ``onsets``, ``z_sign``, ``roll_sign``, ``shape``), and
for the voltage-level backstepping the supply (eq 3.24's voltage floor) and
``A5``."""

SECTION_ONSETS = {"5.2": (("z", 7.0),), "5.3": (("z", 5.0), ("roll", 7.0))}
"""The disturbances' onsets [s] as each section states them: section 5.2 (the
backstepping's 15-degree run) "the disturbances at time 7sec" on the altitude;
section 5.3 (the sliding mode's) the altitude at 5 s and the roll at 7 s."""

ONSETS = {"backstepping": {"stated": "5.2", "swapped": "5.3"},
          "smc": {"stated": "5.3", "swapped": "5.2"}}
"""Law -> the ``onsets`` reading -> the section whose onsets it uses: its own
section's as stated, or the other section's (the two statements read the other
way round)."""

PLACEMENT = {
    "onsets": ("stated", "swapped"),
    "z_sign": ("down", "up"),
    "roll_sign": ("+", "-"),
    "shape": ("pulse", "step"),
}
"""Where the disturbances act, crossed with the disturbed readings only
(``disturbances="pulses"``; an undisturbed reading has no placement):

``onsets``
    ``"stated"``: the section's own onsets (:data:`SECTION_ONSETS`);
    ``"swapped"``: the other section's (:data:`ONSETS`).
``z_sign``
    The altitude force downward (``"down"``, :data:`~quadctl.thesis.scenarios.Z_FORCE`)
    or upward.
``roll_sign``
    The roll torque positive (``"+"``, the side the runs start from,
    :data:`~quadctl.thesis.scenarios.ROLL_TORQUE`) or negative; only where the
    onsets include a roll disturbance.
``shape``
    A :data:`~quadctl.thesis.scenarios.PULSE`-long rectangular pulse, or a step to
    the end of the run.

The sizes are not readings: they are stated from physics (10 % of the hover
thrust, :mod:`quadctl.thesis.scenarios`), never fitted to a table."""

RUNS = (15, 55)
"""The initial tilts [deg] of the runs sections 5.2 and 5.3 describe; in each
section the tables are given after the second (55 deg) one."""

READING_SPACE = {
    "pid": {
        # (loop_output, b3): b3 is only meaningful for an acceleration output
        "output": (("wrench", "1/Izz"), ("acceleration", "1/Izz"), ("acceleration", "l/Izz")),
        "gravity": ("tilt", "constant", "none"),
        # (derivative_filter, filter_start): where the filter starts only matters with one
        "derivative_filter": ((None, "steady"), (SIMULINK_DERIVATIVE_FILTER, "steady"),
                              (SIMULINK_DERIVATIVE_FILTER, "zero")),
        "form": ("parallel", "ideal"),
        "error_units": ("rad", "deg"),
    },
    "backstepping": {
        # (level, z5): the four-step wrench-level design has no z5
        "design": (("voltage", "wrench"), ("voltage", "acceleration"), ("wrench", None)),
        # the voltage level only: eq 3.24's supply, and the unpublished A5
        "supply": ("0 V floor", "unbounded"),
        "a5": ("preset", "unit"),
        "run": RUNS,
        "disturbances": ("pulses", "none"),
    },
    "smc": {
        "switching": ("sign", "saturation", "tanh"),
        "sampling": ("continuous", "zoh"),
        "error_units": ("rad", "deg"),
        "run": RUNS,
        "disturbances": ("pulses", "none"),
    },
}
"""Each law's reading dimensions -> their values (the study enumerates the product;
for the backstepping, ``supply`` and ``a5`` only at the voltage level; the readings
with ``disturbances="pulses"`` crossed with :data:`PLACEMENT`).

The scenario dimensions (:data:`SCENARIO_OPTIONS`):

``run``
    15 or 55: the initial roll, pitch and yaw [deg] of the run the tables follow.
    Sections 5.2 and 5.3 each describe a 15-degree run and then a 55-degree
    one, and give their tables after the second.  (Section 5.1's tables follow
    its two 15-degree runs, the nominal one and the mass-uncertainty one whose
    650 g curves are the nominal run again: one run, so the PID has no such
    dimension.)
``disturbances``
    ``"pulses"``: the pulses the section states the onsets of (section 5.2:
    altitude at 7 s; section 5.3: altitude at 5 s, roll at 7 s), of
    :data:`~quadctl.thesis.scenarios.Z_FORCE`,
    :data:`~quadctl.thesis.scenarios.ROLL_TORQUE`,
    :data:`~quadctl.thesis.scenarios.PULSE` (the sizes are quadctl's assumption,
    10 % of the hover thrust; the thesis gives none), placed as
    :data:`PLACEMENT` reads them; ``"none"``: undisturbed (the
    captions of Figures 5.13-5.16, section 5.2's 55-degree run: "Without
    Disturbances").
``supply``
    ``"0 V floor"``: the motor voltages clipped to the steady-state voltage
    of eq 3.24 at zero speed (0 V, the motors cannot brake);
    ``"unbounded"``: eq 3.24 as printed, any voltage
    (``QuadrotorModel(actuation="voltage", ideal_actuators=True)``).
``a5``
    ``"preset"``: :class:`~quadctl.BacksteppingGains`' documented
    ``A5 = diag(10, 10, 10, 10)``; ``"unit"``: ``A5 = diag(1, 1, 1, 1)``, the
    unit choice for a matrix the thesis does not publish (Table 5.10 gives
    ``A1..A4`` only)."""


def _placements(law):
    """The placement options of a disturbed reading of ``law``, every combination
    (``roll_sign`` only with onsets that include a roll disturbance)."""
    out = []
    for onsets in PLACEMENT["onsets"]:
        has_roll = any(ch == "roll" for ch, _ in SECTION_ONSETS[ONSETS[law][onsets]])
        for z in PLACEMENT["z_sign"]:
            for roll in (PLACEMENT["roll_sign"] if has_roll else (None,)):
                for shape in PLACEMENT["shape"]:
                    out.append((("onsets", onsets), ("z_sign", z))
                               + ((("roll_sign", roll),) if roll is not None else ())
                               + (("shape", shape),))
    return out


def _options_of(law, point):
    """Constructor options (and the scenario's) of one point of a law's space."""
    if law == "pid":
        (lo, b3), grav, (filt, start), form, units = point
        return (("loop_output", lo), ("b3", b3), ("gravity", grav),
                ("derivative_filter", filt), ("filter_start", start), ("form", form),
                ("error_units", units))
    if law == "backstepping":
        (level, z5), supply, a5, run, dist = point
        law_opts = (("level", level),) + ((("z5", z5),) if z5 is not None else ())
        plant = (("supply", supply), ("a5", a5)) if level == "voltage" else ()
        return law_opts + plant + (("run", run), ("disturbances", dist))
    sw, sampling, units, run, dist = point
    return (("switching", sw), ("sampling", sampling), ("error_units", units),
            ("run", run), ("disturbances", dist))


@dataclass(frozen=True)
class Reading:
    """One combination of a law's reading options.

    Attributes
    ----------
    law : {"pid", "backstepping", "smc"}
    options : tuple of (str, object)
        Option name -> value pairs: constructor options of the law; for
        the sliding mode ``("sampling", "continuous" | "zoh")``, the
        scenario's sample-and-hold; for the backstepping and the sliding
        mode the scenario's readings (:data:`SCENARIO_OPTIONS`: ``run``,
        ``disturbances`` and, at the voltage level, ``supply`` and ``a5``),
        which :meth:`model`, :meth:`scenario` and :meth:`controller` (the
        gains' ``A5``) honour.

    Examples
    --------
    >>> r = Reading("smc", (("switching", "sign"), ("sampling", "zoh")))
    >>> r.label, r.controller().switching, r.sample_and_hold
    ('switching=sign, sampling=zoh', 'sign', True)
    """

    law: str
    options: tuple

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"Reading.law must be one of {LAWS}, got {self.law!r}")

    @property
    def label(self) -> str:
        """``"name=value, ..."``."""
        return ", ".join(f"{k}={'none' if v is None else (f'{v:g}' if isinstance(v, float) else v)}"
                         for k, v in self.options)

    @property
    def as_dict(self) -> dict:
        """The options as a dict."""
        return dict(self.options)

    def replace(self, **changes) -> "Reading":
        """This reading with some options changed (in place, order kept; new ones appended).

        Examples
        --------
        >>> r = Reading("smc", (("switching", "sign"), ("run", 15)))
        >>> r.replace(run=55).label
        'switching=sign, run=55'
        """
        opts = [(k, changes.pop(k) if k in changes else v) for k, v in self.options]
        return Reading(self.law, tuple(opts) + tuple(changes.items()))

    @property
    def sample_and_hold(self) -> bool:
        """Whether the law runs as a sampled (zero-order hold) controller."""
        return self.as_dict.get("sampling") == "zoh"

    @property
    def run(self) -> int:
        """Initial tilt [deg] of the run the tables follow (the PID's: 15)."""
        return int(self.as_dict.get("run", 15))

    @property
    def disturbed(self) -> bool:
        """Whether the section's disturbance pulses act (the PID's tables: none)."""
        return self.law != "pid" and self.as_dict.get("disturbances", "pulses") == "pulses"

    @property
    def onsets(self) -> dict:
        """Where the disturbances start when they act: ``{"z": t, "roll": t}`` [s] of
        the section the ``onsets`` reading names (:data:`ONSETS`; default the
        law's own section), empty when undisturbed (and for the PID).

        Examples
        --------
        >>> r = AS_PRINTED["backstepping"].replace(disturbances="pulses")
        >>> r.onsets, r.replace(onsets="swapped").onsets
        ({'z': 7.0}, {'z': 5.0, 'roll': 7.0})
        """
        if not self.disturbed:
            return {}
        return dict(SECTION_ONSETS[ONSETS[self.law][self.as_dict.get("onsets", "stated")]])

    def law_options(self) -> dict:
        """The options passed to the law's constructor (not the sampling, nor the
        scenario's and plant's readings, :data:`SCENARIO_OPTIONS`)."""
        return {k: v for k, v in self.options if k != "sampling" and k not in SCENARIO_OPTIONS}

    def gains(self, preset=None):
        """The thesis's gains of the law (Tables 5.5, 5.10 and 5.15), with this
        reading's ``A5`` for the voltage-level backstepping."""
        return self.controller(preset).gains

    def controller(self, preset=None):
        """The law with these readings (and a gain preset for the PID).

        Parameters
        ----------
        preset : str, optional
            PID only: a key of ``PID_PRESETS`` (default ``"apso"``).

        Returns
        -------
        Controller
        """
        opts = self.law_options()
        if self.law == "pid":
            from ..controllers.pid import PID

            return PID.preset(preset or "apso", **opts)
        if self.law == "backstepping":
            from ..controllers.backstepping import Backstepping, BacksteppingGains

            gains = None
            if self.as_dict.get("a5") == "unit":
                gains = BacksteppingGains().replace(**{f"a5_{i}": 1.0 for i in range(1, 5)})
            return Backstepping(gains=gains, **opts)
        from ..controllers.smc import SlidingMode

        return SlidingMode(**opts)

    def plant_options(self) -> dict:
        """The :func:`~quadctl.thesis.scenarios.thesis_model` options of the law's
        plant: ``actuation`` and ``ideal_actuators`` (for the voltage-level
        backstepping, ``supply``: ``"unbounded"`` is ``ideal_actuators=True``,
        ``"0 V floor"`` the clipped supply).

        Examples
        --------
        >>> REPRODUCTION["backstepping"].plant_options()
        {'actuation': 'voltage', 'ideal_actuators': True}
        >>> AS_PRINTED["smc"].plant_options()
        {'actuation': 'wrench', 'ideal_actuators': True}
        """
        if self.law == "backstepping" and self.as_dict.get("level") == "voltage":
            unbounded = self.as_dict.get("supply") == "unbounded"
            return {"actuation": "voltage", "ideal_actuators": unbounded}
        return {"actuation": "wrench", "ideal_actuators": True}

    def model(self, **options) -> QuadrotorModel:
        """The plant of the law's tables: ideal actuators (PID, sliding mode,
        four-step backstepping) or the voltage-driven motors (five-step
        backstepping), their supply floored at 0 V or unbounded (``supply``);
        :meth:`plant_options`, with ``options`` (e.g. ``fidelity``) added."""
        return thesis_model(**{**self.plant_options(), **options})

    def scenario(self, **disturbances):
        """The scenario of the law's tables: Tables 5.1-5.4, 15 degrees; 5.6-5.9
        and 5.11-5.14, the reading's ``run`` (15 or 55 degrees) with, when its
        ``disturbances`` are ``"pulses"``, the section's pulses (5.2: altitude at
        7 s; 5.3: altitude at 5 s, roll at :data:`ROLL_PULSE_AT`).

        The placement readings (:data:`PLACEMENT`) move the onsets to the other
        section's, flip the force's and the torque's signs, or make the pulses
        steps.

        Parameters
        ----------
        **disturbances
            ``z_force``, ``roll_torque`` overriding the sizes, in the default
            directions (downward, positive roll; ``z_sign="up"`` and
            ``roll_sign="-"`` flip them too).

        Returns
        -------
        Scenario
        """
        from .scenarios import ROLL_TORQUE, Z_FORCE

        if self.law == "pid":
            return study_scenario(15)
        o, on = self.as_dict, self.onsets
        fz = float(disturbances.pop("z_force", Z_FORCE))
        tx = float(disturbances.pop("roll_torque", ROLL_TORQUE))
        if disturbances:
            raise TypeError(f"unknown disturbance options {sorted(disturbances)}")
        return study_scenario(self.run, z_dist_at=on.get("z"), roll_dist_at=on.get("roll"),
                              z_force=-fz if o.get("z_sign") == "up" else fz,
                              roll_torque=-tx if o.get("roll_sign") == "-" else tx,
                              step=o.get("shape") == "step",
                              sample_and_hold=self.sample_and_hold)


def readings(law: str, *, quick: bool = False) -> tuple:
    """Every combination of a law's reading options.

    Parameters
    ----------
    law : {"pid", "backstepping", "smc"}
    quick : bool
        PID only: one option changed at a time from quadctl's PID
        (:data:`QUADCTL_VARIANTS`), and the acceleration output with each
        gravity compensation and derivative filter (17 readings instead of
        108), for the quick study.

    Returns
    -------
    tuple of Reading

    Examples
    --------
    >>> [r.label for r in readings("smc")][0]
    'switching=sign, sampling=continuous, error_units=rad, run=15, disturbances=pulses, onsets=stated, z_sign=down, roll_sign=+, shape=pulse'
    >>> sorted({tuple(k for k, _ in r.options[1:]) for r in readings("backstepping")
    ...         if not r.disturbed})
    [('run', 'disturbances'), ('z5', 'supply', 'a5', 'run', 'disturbances')]
    >>> sorted({tuple(k for k, _ in r.options if k in PLACEMENT) for r in readings("smc")})
    [(), ('onsets', 'z_sign', 'roll_sign', 'shape'), ('onsets', 'z_sign', 'shape')]
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}, got {law!r}")
    space = READING_SPACE[law]
    if quick and law == "pid":
        base = [v[0] for v in space.values()]
        points = [tuple(base)]
        for i, vals in enumerate(space.values()):
            for v in vals[1:]:
                p = list(base)
                p[i] = v
                points.append(tuple(p))
        # the acceleration output with each gravity compensation and derivative filter
        points += [(space["output"][1], g, f, "parallel", "rad") for g in space["gravity"]
                   for f in space["derivative_filter"]]
        seen, out = set(), []
        for p in points:
            if p not in seen:
                seen.add(p)
                out.append(p)
        points = out
    else:
        points = list(itertools.product(*space.values()))
    # the backstepping's supply and A5 only at the voltage level: one wrench-level
    # reading per run and disturbance placement; every disturbed reading in every
    # placement (PLACEMENT), each next to the others of its law reading (they share
    # its closed loop: only the scenario's numbers differ)
    out = []
    for p in points:
        r = Reading(law, _options_of(law, p))
        if r.disturbed:
            out += [Reading(law, r.options + pl) for pl in _placements(law)]
        else:
            out.append(r)
    return tuple(dict.fromkeys(out))


AS_PRINTED = {
    "pid": Reading("pid", (("loop_output", "wrench"), ("b3", "1/Izz"), ("gravity", "none"),
                           ("derivative_filter", None), ("filter_start", "steady"),
                           ("form", "parallel"),
                           ("error_units", "rad"))),
    "backstepping": Reading("backstepping", (("level", "voltage"), ("z5", "wrench"),
                                             ("supply", "unbounded"), ("a5", "preset"),
                                             ("run", 55), ("disturbances", "none"))),
    "smc": Reading("smc", (("switching", "sign"), ("sampling", "continuous"),
                           ("error_units", "rad"), ("run", 55), ("disturbances", "none"))),
}
"""Each law as chapter 4 prints it, on the run chapter 5 gives its tables after:
eqs 4.6-4.10 (``U`` is the PID output, no hover term), eqs 4.34-4.40 (five
steps, eq 4.35's wrench error) driving eq 3.24's motors with no supply limit
(the thesis states none), eqs 4.46-4.54 (``sign``, a continuous-time law, in
SI units); for the backstepping and the sliding mode the 55-degree run,
undisturbed (each section describes its 55-degree run last, just before its
tables, and states no disturbance on it; Figures 5.13-5.16: "Without
Disturbances").  ``A5``, which the thesis does not give, is quadctl's
documented preset."""

QUADCTL_VARIANTS = {
    "pid": Reading("pid", (("loop_output", "wrench"), ("b3", "1/Izz"), ("gravity", "tilt"),
                           ("derivative_filter", None), ("filter_start", "steady"),
                           ("form", "parallel"),
                           ("error_units", "rad"))),
    "backstepping": Reading("backstepping", (("level", "voltage"), ("z5", "acceleration"),
                                             ("supply", "0 V floor"), ("a5", "preset"),
                                             ("run", 15), ("disturbances", "none"))),
    "smc": Reading("smc", (("switching", "saturation"), ("sampling", "continuous"),
                           ("error_units", "rad"), ("run", 55), ("disturbances", "none"))),
}
"""quadctl's improved variants, shown next to the thesis's laws on the run of
the reproduction's reading: the PID with tilt-compensated hover thrust
(quadctl's earlier default), the backstepping with the last error in
acceleration units (``V5' = -sum z^T A z`` exactly, about 41 V from 55 degrees
instead of about 240 V) on motors that cannot brake (0 V floor) with quadctl's
``A5``, the sliding mode with a boundary layer (no chattering)."""


REPRODUCTION = {
    "pid": Reading("pid", (("loop_output", "acceleration"), ("b3", "1/Izz"),
                           ("gravity", "tilt"),
                           ("derivative_filter", SIMULINK_DERIVATIVE_FILTER),
                           ("filter_start", "steady"), ("form", "parallel"),
                           ("error_units", "rad"))),
    "backstepping": Reading("backstepping", (("level", "voltage"), ("z5", "wrench"),
                                             ("supply", "unbounded"), ("a5", "unit"),
                                             ("run", 15), ("disturbances", "none"))),
    "smc": AS_PRINTED["smc"],
}
"""The readings the reproduction's sections use when they are not given
theirs: what :func:`chosen` picks from the full rankings (the study ranks
again on every run and uses its own pick; the tests check these for the
backstepping and sliding-mode laws).

* PID: quadctl's reading, the loop output a commanded acceleration with
  tilt-compensated hover thrust and Simulink's derivative filter.
* Backstepping: eqs 4.34-4.40 as printed, with ``A5 = diag(1, 1, 1, 1)``, on
  eq 3.24's motors with no supply limit, from 15 degrees, undisturbed: every
  settling and rise time of Tables 5.6-5.9 within 3 % (mean distance about
  0.005; the closest disturbed reading, ``A5 = 10 I`` from 55 degrees with
  section 5.3's onsets, about 0.021; with section 5.2's own altitude pulse at
  7 s at best about 0.033; undisturbed from 55 degrees about 0.028).
* Sliding mode: eqs 4.46-4.54 as printed (``sign``, continuous, SI units)
  from 55 degrees, undisturbed: within :data:`TIE` of the best reading (the
  boundary layers, 0.0004 closer), and clearly closer than any reading from
  15 degrees (the degree reading there, the closest, about 0.114).  No
  disturbance placement comes closer: the altitude-only ones tie the
  undisturbed run (the altitude moves by 0.3 mm at most), and section 5.3's
  roll torque at 7 s takes the roll out of the band Table 5.11 says it
  settled in at 2.69 s."""


FLOORS = {"SettlingTime": 0.05, "RiseTime": 0.05, "Overshoot": 1.0}
"""Scale below which two numbers count as equally small: 0.05 s for times,
1 % for overshoot (so 0 % against 0.0001 % is a distance of 1e-4, not 1)."""
SSE_TOL = {"angle": 0.1, "z": 0.01}
"""A steady-state error within 0.1 deg (angles) or 1 cm (altitude) reproduces
the thesis's "Approx. 0"."""


def distance(ours, thesis, metric=None, channel=None):
    """How far our number is from the thesis's, in [0, 1].

    ``|a - b| / max(|a|, |b|, floor)`` with the metric's floor
    (:data:`FLOORS`); for the steady-state error, whose published value is
    "Approx. 0", 0 when ``|ours|`` is within :data:`SSE_TOL` and 1 otherwise.
    An unstable run or a missing number is 1.

    Examples
    --------
    >>> distance(1.0, 1.0), distance(2.0, 1.0), distance(1e-4, 0.0, "Overshoot")
    (0.0, 0.5, 0.0001)
    """
    if isinstance(ours, str):
        return 1.0
    if ours is None or (isinstance(ours, float) and math.isnan(ours)):
        return 1.0
    if metric == "SteadyStateError":
        angle = channel is None or _channel(channel).is_angle
        tol = SSE_TOL["angle" if angle else "z"]
        return 0.0 if abs(ours) <= tol else 1.0
    if isinstance(thesis, str) or thesis is None or math.isnan(thesis):
        return 1.0
    d = max(abs(ours), abs(thesis), FLOORS.get(metric, 0.0))
    return 0.0 if d < 1e-12 else min(1.0, abs(ours - thesis) / d)


def law_entries(law: str) -> tuple:
    """The published entries a law is scored against.

    Parameters
    ----------
    law : {"pid", "backstepping", "smc"}

    Returns
    -------
    tuple of (table, channel, column, metric, value)

    Examples
    --------
    >>> len(law_entries("pid")), law_entries("smc")[0]
    (36, ('5.11', 'phi', 'Sliding mode', 'SettlingTime', 2.69))
    """
    out = []
    for tab, (sec, ch, cols) in CHANNEL_TABLES.items():
        if sec != law:
            continue
        for col, pub in cols.items():
            for m in SCORED_METRICS:
                out.append((tab, ch, col, m, pub[m]))
    return tuple(out)


def fidelity(entries) -> dict:
    """The issue metric and the per-entry distance of a set of (thesis, ours) entries.

    Parameters
    ----------
    entries : iterable of dict
        Keys ``channel``, ``metric``, ``thesis``, ``ours`` (a number, or a
        string such as ``"unstable (t = ...)"``, or NaN when not settled).

    Returns
    -------
    dict
        ``settling``, ``rise``: mean ``|ln(ours / thesis)|``; ``overshoot``:
        mean ``|ours - thesis|`` [pp]; ``distance``: mean study distance.  A
        missing or unstable entry counts as ``inf`` in the first three.

    Examples
    --------
    >>> f = fidelity([dict(channel="phi", metric="SettlingTime", thesis=2.0, ours=2.0 * math.e),
    ...               dict(channel="phi", metric="Overshoot", thesis=1.0, ours=3.0)])
    >>> round(f["settling"], 6), f["overshoot"], math.isnan(f["rise"])
    (1.0, 2.0, True)
    """
    acc = {"SettlingTime": [], "RiseTime": [], "Overshoot": []}
    dist = []
    for e in entries:
        m, ours, th = e["metric"], e["ours"], e["thesis"]
        dist.append(distance(ours, th, m, e["channel"]))
        bad = isinstance(ours, str) or ours is None or not math.isfinite(ours)
        if m == "Overshoot":
            acc[m].append(math.inf if bad else abs(ours - th))
        else:
            acc[m].append(math.inf if bad or ours <= 0 else abs(math.log(ours / th)))

    def mean(v):
        return float(np.mean(v)) if v else float("nan")

    return {"settling": mean(acc["SettlingTime"]), "rise": mean(acc["RiseTime"]),
            "overshoot": mean(acc["Overshoot"]), "distance": mean(dist)}


@dataclass(frozen=True)
class ReadingScore:
    """How close one reading's simulation comes to the published tables.

    Attributes
    ----------
    reading : Reading
    settling, rise : float
        Mean ``|ln(ours / thesis)|`` of the settling and rise times.
    overshoot : float
        Mean ``|ours - thesis|`` of the overshoots [percentage points].
    distance : float
        Mean per-entry distance (:func:`distance`).
    entries : tuple of dict
        Every scored entry (``table``, ``channel``, ``column``, ``metric``,
        ``thesis``, ``ours``).
    peak_command : float
        Largest ``|command|`` over the runs (N / N m, or V at the voltage level).
    """

    reading: Reading
    settling: float
    rise: float
    overshoot: float
    distance: float
    entries: tuple = field(default=(), repr=False)
    peak_command: float = float("nan")


def _value(info, metric):
    if info is None:
        return float("nan")
    if info.unstable:
        return f"unstable (t = {info.t_unstable:.2f} s)"
    return float(getattr(info, metric))


def score_reading(reading: Reading, **disturbances) -> ReadingScore:
    """Simulate the thesis's scenario(s) of a law under one reading and score it.

    The PID's three gain sets of Table 5.5 share the reading's closed loop:
    they run as one batch (:func:`~quadctl.simulate_batch`, the same numbers
    as three :func:`~quadctl.simulate` calls).

    Parameters
    ----------
    reading : Reading
    **disturbances
        ``z_force``, ``roll_torque``: pulse sizes other than the study's.

    Returns
    -------
    ReadingScore

    Examples
    --------
    >>> s = score_reading(AS_PRINTED["backstepping"])      # doctest: +SKIP
    >>> round(s.settling, 2)                                # doctest: +SKIP
    0.05
    """
    model = reading.model()
    sc = reading.scenario(**disturbances)
    if reading.law == "pid":
        cols = list(PID_COLUMNS)
        gains = [reading.controller(PID_COLUMNS[c]).gains for c in cols]
        runs = dict(zip(cols, simulate_batch(model, reading.controller(), sc, gains=gains,
                                             labels=cols, workers=1)))
    else:
        runs = {_column(reading.law): simulate(model, reading.controller(), sc,
                                               label=_column(reading.law))}
    return _scored(reading, runs)


def _column(law):
    """The one column of the backstepping's and the sliding mode's tables."""
    return next(iter(next(v for v in CHANNEL_TABLES.values() if v[0] == law)[2]))


def _scored(reading, runs):
    """The :class:`ReadingScore` of a reading's runs (table column -> result)."""
    infos = {col: stepinfo(r) for col, r in runs.items()}
    entries = tuple(dict(table=tab, channel=ch, column=col, metric=m, thesis=th,
                         ours=_value(infos[col][ch], m))
                    for tab, ch, col, m, th in law_entries(reading.law))
    f = fidelity(entries)
    peak = max(float(np.max(np.abs(r.u))) if len(r.u) else float("nan") for r in runs.values())
    return ReadingScore(reading, f["settling"], f["rise"], f["overshoot"], f["distance"],
                        entries, peak)


def _loop_key(reading):
    """What a reading's closed loop and initial state are: its options but the
    disturbances and their placement (readings with the same key differ only in
    the scenario's disturbance numbers)."""
    skip = {"disturbances", *PLACEMENT}
    return reading.law, tuple((k, v) for k, v in reading.options if k not in skip)


def _groups(rs) -> dict:
    """The readings by the closed loop they share (:func:`_loop_key`; every PID reading
    its own), in order."""
    groups = {}
    for r in rs:
        groups.setdefault(_loop_key(r) if r.law != "pid" else (r,), []).append(r)
    return groups


def score_readings(rs) -> list:
    """:func:`score_reading` of several readings, those that share a closed loop and
    differ only in their disturbances (:data:`PLACEMENT`, ``disturbances``) run
    together (:func:`~quadctl.simulation.runs.simulate_scenarios`): each disturbed
    run goes on from the undisturbed one's state shortly before its first onset.
    The same scores as one :func:`score_reading` each.

    Parameters
    ----------
    rs : sequence of Reading

    Returns
    -------
    list of ReadingScore
        In the order of ``rs``.
    """
    got = {}
    for group in _groups(rs).values():
        head = group[0]
        if head.law == "pid" or len(group) == 1:
            got.update((r, score_reading(r)) for r in group)
            continue
        # the undisturbed run first: each disturbed one is that run until its first
        # onset (causality), so it goes on from there (two samples before, so that no
        # step of the shared part reaches the onset)
        quiet = head.replace(disturbances="none")
        quiet = Reading(head.law, tuple((k, v) for k, v in quiet.options if k not in PLACEMENT))
        members = [quiet] + [r for r in group if r != quiet]
        scenarios = [r.scenario() for r in members]
        shared = [0] + [max(0, int(math.floor(min(r.onsets.values()) / sc.dt)) - 2)
                        if r.onsets else 0 for r, sc in zip(members[1:], scenarios[1:])]
        col = _column(head.law)
        runs = simulate_scenarios(head.model(), head.controller(), scenarios,
                                  labels=[col] * len(members), shared_steps=shared)
        got.update((r, _scored(r, {col: run})) for r, run in zip(members, runs)
                   if r in group)
    return [got[r] for r in rs]


def _kept(law):
    """The readings of a law the study goes on with: scored in the study's own process."""
    return {AS_PRINTED[law], QUADCTL_VARIANTS[law], REPRODUCTION[law]}


def _score_all(rs, law, workers):
    """:func:`score_readings` of every reading, in order: the readings of one closed
    loop (:func:`_loop_key`) together, the groups without one of :func:`_kept`
    scored where ``workers`` says while this process scores those."""
    if workers is None:
        return score_readings(rs)
    from ..campaigns.workers import run_tasks

    keep = set(_groups(_kept(law)))
    groups = _groups(rs)
    local = [r for k, g in groups.items() if k in keep for r in g]
    remote = [tuple(g) for k, g in groups.items() if k not in keep]
    if hasattr(workers, "submit"):  # an executor or a Dask client: under way meanwhile
        futures = [workers.submit(score_readings, g) for g in remote]
        try:
            got = dict(zip(local, score_readings(local)))
            for g, f in zip(remote, futures):
                got.update(zip(g, f.result()))
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    else:
        got = dict(zip(local, score_readings(local)))
        for g, scores in zip(remote, run_tasks(score_readings, [(g,) for g in remote], workers)):
            got.update(zip(g, scores))
    return [got[r] for r in rs]


def rank_readings(law: str, *, quick: bool = False, progress=None, workers=None) -> tuple:
    """Score every reading of a law; best (smallest mean distance) first.

    Every reading is its own closed loop (a law of another structure), so
    scoring them is building their loops: with ``workers`` they are built
    and scored in other processes at the same time.  The ranking is the
    same wherever the readings are scored.

    Parameters
    ----------
    law : {"pid", "backstepping", "smc"}
    quick : bool
        See :func:`readings`.
    progress : quadctl._progress.Progress, optional
        Gets one line per law.
    workers : executor, pool, Dask client or map-like callable, optional
        Where to score the readings, as ``workers`` of
        :func:`quadctl.campaigns.workers.run_tasks` (for instance a
        ``concurrent.futures.ProcessPoolExecutor``).  The law as printed,
        :data:`QUADCTL_VARIANTS` and :data:`REPRODUCTION` are scored in this
        process all the same (the study goes on with their loops), while the
        others are under way in ``workers`` when it takes ``submit``.
        ``None``: every reading here, one after the other.

    Returns
    -------
    tuple of ReadingScore

    Examples
    --------
    >>> best = rank_readings("backstepping")[0]             # doctest: +SKIP
    >>> best.reading.label                                  # doctest: +SKIP
    'level=voltage, z5=wrench'
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}, got {law!r}")
    scores = _score_all(readings(law, quick=quick), law, workers)
    scores.sort(key=lambda s: (s.distance if math.isfinite(s.distance) else math.inf))
    if progress is not None:
        progress.write(f"{law} readings: best {scores[0].reading.label} "
                       f"(distance {scores[0].distance:.3f}, {len(scores)} scored)")
    return tuple(scores)


TIE = 0.005
"""Mean-distance margin within which the law as printed is preferred to a
better-scoring reading (differences this small are below what the published
two- or three-digit numbers resolve)."""


def chosen(law: str, scores) -> ReadingScore:
    """The reading the reproduction uses: the law as printed if it scores
    within :data:`TIE` of the best, else the best; of readings the ranking
    cannot tell apart (the same mean distance to three digits), the one that
    changes the fewest options of the law as printed.

    Parameters
    ----------
    law : {"pid", "backstepping", "smc"}
    scores : sequence of ReadingScore
        Best first (:func:`rank_readings`).

    Returns
    -------
    ReadingScore

    Examples
    --------
    >>> a, b = AS_PRINTED["smc"], QUADCTL_VARIANTS["smc"]
    >>> chosen("smc", [ReadingScore(b, 0, 0, 0, 0.148), ReadingScore(a, 0, 0, 0, 0.149)]).reading == a
    True
    >>> c, d = a.replace(sampling="zoh", run=15), a.replace(run=15)   # two options, one
    >>> chosen("smc", [ReadingScore(c, 0, 0, 0, 0.1141), ReadingScore(d, 0, 0, 0, 0.1143),
    ...                ReadingScore(a, 0, 0, 0, 0.139)]).reading == d
    True
    """
    best = scores[0]
    printed = next((s for s in scores if s.reading == AS_PRINTED[law]), None)
    if printed is not None and printed.distance <= best.distance + TIE:
        return printed
    # readings the ranking cannot tell apart (the same mean distance to the three
    # digits it shows): the one that changes the fewest options of the printed law
    same = [s for s in scores if round(s.distance, 3) == round(best.distance, 3)]
    base = AS_PRINTED[law].as_dict
    return min(same, key=lambda s: (sum(v != base.get(k) for k, v in s.reading.options),
                                    s.distance))


def _split_label(reading):
    """(the law's options, the scenario's) of a reading's label."""
    law = Reading(reading.law, tuple((k, v) for k, v in reading.options
                                     if k not in SCENARIO_OPTIONS)).label
    scene = Reading(reading.law, tuple((k, v) for k, v in reading.options
                                       if k in SCENARIO_OPTIONS)).label
    return law, scene or "15 deg"


def ranking_table(law: str, scores, *, top: int | None = None) -> Table:
    """The ranking of a law's readings as a :class:`~quadctl.Table`.

    Parameters
    ----------
    law : {"pid", "backstepping", "smc"}
    scores : sequence of ReadingScore
        As returned by :func:`rank_readings` (best first).
    top : int, optional
        Show only the first ``top`` rows (plus the as-printed law and
        quadctl's variant if they rank lower).

    Returns
    -------
    Table

    Examples
    --------
    >>> r = AS_PRINTED["smc"]
    >>> t = ranking_table("smc", [ReadingScore(r, 0.1, 0.2, 0.0, 0.05)])
    >>> t.cells[0][1], t.cells[0][2], t.cells[0][-1]
    ('switching=sign, sampling=continuous, error_units=rad', 'run=55, disturbances=none', 'as printed; used')
    """
    marks = {AS_PRINTED[law]: "as printed", QUADCTL_VARIANTS[law]: "quadctl variant"}
    used = chosen(law, scores).reading if len(scores) else None
    rows = []
    for i, s in enumerate(scores):
        if top is not None and i >= top and s.reading not in marks:
            continue
        note = [marks[s.reading]] if s.reading in marks else []
        if s.reading == used:
            note.append("used")
        law_part, scene = _split_label(s.reading)
        rows.append([i + 1, law_part, scene, s.settling, s.rise, s.overshoot, s.distance,
                     s.peak_command, "; ".join(note)])
    unit = "V" if law == "backstepping" else "N, N m"
    return Table(["rank", "reading", "scenario", "settling |ln ratio|", "rise |ln ratio|",
                  "overshoot diff. (pp)", "mean distance", f"peak command ({unit})", "note"],
                 rows, title=f"Readings of the {law} law",
                 caption="Thesis gains, every combination of the options the thesis leaves "
                         "open, of the law and of the scenario (run: the initial tilt in "
                         "degrees of the run the tables follow; disturbances: the section's "
                         "pulses or none, and where disturbed their placement: onsets as "
                         "stated or the other section's, altitude force down or up, roll "
                         "torque sign, pulse or step, of sizes assumed at 10 % of the hover "
                         "thrust; supply: eq 3.24's motors with a 0 V floor or "
                         "unbounded; a5: quadctl's preset A5 = 10 I or the unit A5 = I); mean over the published settling, "
                         "rise and overshoot entries; ranked by the mean per-entry distance; "
                         f"'used': the reproduction's reading (the law as printed when within "
                         f"{TIE:g} of the best; of readings with the same mean distance to three "
                         f"digits, the one that changes the fewest printed options).",
                 fmt=".3g")


# ----------------------------------------------------------------------------
# disturbance sizes from what the thesis states
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class DisturbanceEstimate:
    """Pulse sizes the thesis's published settling times would imply (a diagnostic:
    the sizes flown are stated, :mod:`quadctl.thesis.scenarios`, not these).

    Attributes
    ----------
    roll_torque_max : float
        Largest roll-torque pulse [N m] (0.2 s at 7 s) after which the
        sliding-mode roll stays in its 2 % band, as Table 5.11's 2.69 s
        settling (before the pulse) says it did.
    z_force : float
        Downward altitude pulse [N] (0.2 s at 7 s) after which the
        backstepping altitude re-enters its 2 % band at Table 5.9's 7.42 s.
    """

    roll_torque_max: float
    z_force: float


PULSE_SIZING = {
    "backstepping": Reading("backstepping", (("level", "voltage"), ("z5", "wrench"),
                                             ("supply", "0 V floor"), ("a5", "preset"),
                                             ("run", 15), ("disturbances", "pulses"))),
    "smc": AS_PRINTED["smc"].replace(run=15, disturbances="pulses"),
}
"""The readings :func:`estimate_disturbances` measures the implied sizes under
by default (the 15-degree runs with the sections' pulses; for the backstepping
the 0 V floor and ``A5 = 10 I``, the reading of the first pass of the study,
under which the sizes used to be fitted).  The sizes flown no longer come
from these estimates: they are stated (10 % of the hover thrust,
:mod:`quadctl.thesis.scenarios`)."""


def _disturbed(reading):
    """The reading on its 15-degree run with the section's pulses (where they act)."""
    return reading.replace(run=15, disturbances="pulses")


def _settling(law_reading, ch, **dist):
    r = simulate(law_reading.model(), law_reading.controller(), law_reading.scenario(**dist))
    return stepinfo(r)[ch].SettlingTime


def _bisect(pred, lo, hi, n=14):
    """Largest x in [lo, hi] with pred(x) true (pred monotone, true at lo)."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if pred(mid):
            lo = mid
        else:
            hi = mid
    return lo


def estimate_disturbances(smc: Reading | None = None,
                          backstepping: Reading | None = None) -> DisturbanceEstimate:
    """Estimate the thesis's disturbance sizes from its settling times.

    Parameters
    ----------
    smc, backstepping : Reading, optional
        The readings of the two laws (default: :data:`PULSE_SIZING`), each
        flown on its 15-degree run with the section's pulses, whatever its
        ``run`` and ``disturbances``.

    Returns
    -------
    DisturbanceEstimate

    Examples
    --------
    >>> est = estimate_disturbances()                        # doctest: +SKIP
    >>> est.roll_torque_max < 0.01                           # doctest: +SKIP
    True
    """
    smc = smc or PULSE_SIZING["smc"]
    bs = backstepping or PULSE_SIZING["backstepping"]
    for name, r, law in (("smc", smc, "smc"), ("backstepping", bs, "backstepping")):
        if not isinstance(r, Reading) or r.law != law:
            raise TypeError(f"{name} must be a Reading of the {law} law, got {r!r}")
    return DisturbanceEstimate(_roll_torque_bound(_disturbed(smc)), -_z_force(_disturbed(bs)))


@functools.lru_cache(maxsize=8)
def _roll_torque_bound(smc: Reading) -> float:
    """Table 5.11's roll settles at 2.69 s although the roll pulse comes at 7 s: the
    largest pulse [N m] that never takes it out of its band again (a bisection of
    14 runs; kept per reading, so a second estimate with the same reading runs none)."""
    roll = _channel("roll").state
    return _bisect(lambda a: _settling(smc, roll, roll_torque=a) < ROLL_PULSE_AT, 0.0, 0.01)


@functools.lru_cache(maxsize=8)
def _z_force(bs: Reading) -> float:
    """The downward altitude pulse [N] that makes backstepping re-enter its band at
    Table 5.9's 7.42 s (a bisection of 14 runs, kept per reading)."""
    z = _channel("altitude").state
    t_z_bs = CHANNEL_TABLES["5.9"][2]["Backstepping"]["SettlingTime"]
    return _bisect(lambda f: _settling(bs, z, z_force=-f) <= t_z_bs, 0.0, 2.0)

