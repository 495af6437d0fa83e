"""The study's numbers as frozen records.

Every section of :mod:`quadctl.thesis.study` returns what it measured as
records (:attr:`Section.distance_rows <quadctl.thesis.study.Section.distance_rows>`
and :attr:`Section.records <quadctl.thesis.study.Section.records>`); its
tables, captions, texts and the findings of :mod:`quadctl.thesis.findings`
are views built from them.  No verdict reads a rendered table: a renamed row
label, a caption or another number format changes the report's text, never
a claim.

=======================  =============================================================
:class:`Measure`         one measured number, or the time its run diverged
:class:`ChannelEntry`    one published entry of Tables 5.1-5.14 with ours
:class:`GainSetCost`     the eq 5.1 cost of one PID gain set (table ``"pid costs"``)
:class:`MassRun`         one run of the PID mass uncertainty (Figures 5.5-5.8)
:class:`RotorDemand`     one gain set's rotor demand and its run on limited rotors
:class:`RunOutcome`      how one run of a law section or of the comparison ends
:class:`TableDistance`   the distance summary of one published table
:class:`Finding`         one finding by id (``tables/findings.csv``)
=======================  =============================================================

Examples
--------
>>> from quadctl.thesis.records import ChannelEntry, Measure
>>> e = ChannelEntry("5.11", "phi", "Sliding mode", "SettlingTime", 2.69, Measure(2.5))
>>> e.law, round(e.distance, 4), Measure(t_unstable=1.234).cell()
('smc', 0.0706, 'unstable (t = 1.23 s)')
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..channels import channel as _channel
from .published import CHANNEL_TABLES, METRIC_ROWS
from .readings import distance as _distance

__all__ = ["Measure", "ChannelEntry", "GainSetCost", "MassRun", "RotorDemand", "RunOutcome",
           "TableDistance", "Finding", "SOURCES", "LAW_KEYS"]

SOURCES = ("thesis", "quadctl")
"""Where a gain set comes from: the thesis's tables or quadctl's own tuning."""

LAW_KEYS = ("pid", "backstepping", "smc")
"""The laws of chapter 4, as the records name them."""


def _real(name, v):
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(v).__name__} {v!r}")
    return float(v)


def _choice(name, v, allowed):
    if v not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {v!r}")


def _measures(name, v):
    v = tuple(v)
    for i, m in enumerate(v):
        if not isinstance(m, Measure):
            raise TypeError(f"{name}[{i}] must be a Measure, got {type(m).__name__} {m!r}")
    return v


@dataclass(frozen=True)
class Measure:
    """One number a run measured, or why it has none.

    Attributes
    ----------
    value : float
        The number, in the unit its record states (s for times, % for
        overshoots, deg or m for steady-state errors); NaN when the response
        has none (it never settles or rises) and when the run diverged.
    t_unstable : float or None
        Time [s] at which the run diverged (its simulation's finiteness
        rule), if known; None for a run that did not.
    unstable : bool
        Whether the run diverged (true whenever ``t_unstable`` is given).

    Examples
    --------
    >>> Measure(1.5).cell(), Measure(1.5).number, Measure(float("nan")).number
    (1.5, 1.5, None)
    >>> m = Measure(t_unstable=0.5)
    >>> m.unstable, m.cell()
    (True, 'unstable (t = 0.50 s)')
    """

    value: float = math.nan
    t_unstable: float | None = None
    unstable: bool = False

    def __post_init__(self):
        object.__setattr__(self, "value", _real("Measure.value", self.value))
        if not isinstance(self.unstable, (bool, np.bool_)):
            raise TypeError(f"Measure.unstable must be a bool, got {self.unstable!r}")
        if self.t_unstable is not None:
            object.__setattr__(self, "t_unstable",
                               _real("Measure.t_unstable", self.t_unstable))
        if self.unstable or self.t_unstable is not None:
            object.__setattr__(self, "unstable", True)
            object.__setattr__(self, "value", math.nan)

    @classmethod
    def of(cls, info, metric: str, channel: str) -> "Measure":
        """A step metric of a :class:`~quadctl.StepInfo` in the thesis's units.

        Parameters
        ----------
        info : StepInfo or None
            The channel's step metrics (None: not measured, NaN).
        metric : str
            A name of :data:`~quadctl.thesis.published.METRIC_ROWS`.
        channel : str
            The channel's state name (the steady-state error is shown in
            degrees for the angles, in metres for the altitude).

        Returns
        -------
        Measure
        """
        if metric not in METRIC_ROWS:
            raise ValueError(f"metric must be one of {METRIC_ROWS}, got {metric!r}")
        if info is None:
            return cls()
        if info.unstable:
            return cls(t_unstable=info.t_unstable, unstable=True)
        v = float(getattr(info, metric))
        if metric == "SteadyStateError":
            v = abs(v) * _channel(channel).scale
        return cls(v)

    @property
    def number(self) -> float | None:
        """The value if there is one (finite, of a run that did not diverge), else None."""
        if self.unstable or not math.isfinite(self.value):
            return None
        return self.value

    def cell(self):
        """The value as a table shows it: the number (NaN shows "n/a"), or
        ``"unstable (t = ... s)"`` (``"unstable"`` when the time is not known)."""
        if self.unstable:
            return "unstable" if self.t_unstable is None else \
                f"unstable (t = {self.t_unstable:.2f} s)"
        return self.value


@dataclass(frozen=True)
class ChannelEntry:
    """One published entry of the channel tables (5.1-5.4, 5.6-5.9, 5.11-5.14) with ours.

    Attributes
    ----------
    table : str
        The thesis's table (``"5.1"``), a key of
        :data:`~quadctl.thesis.published.CHANNEL_TABLES`.
    channel : str
        The channel's state name (``"phi"``, ``"theta"``, ``"psi"``, ``"z"``).
    column : str
        The table's column: the thesis's gain set (``"Adaptive PSO"``) or law
        (``"Sliding mode"``).
    metric : str
        ``"SettlingTime"`` [s], ``"RiseTime"`` [s], ``"Overshoot"`` [%] or
        ``"SteadyStateError"`` [deg or m].
    thesis : float or str
        The published number (the steady-state errors are the thesis's
        ``"≈ 0"``).
    ours : Measure
        The thesis's gains on quadctl's model.
    tuned : Measure or None
        The gains quadctl's own tuning found (None where nothing was tuned:
        the trial-and-error column).
    """

    table: str
    channel: str
    column: str
    metric: str
    thesis: object
    ours: Measure
    tuned: Measure | None = None

    def __post_init__(self):
        _choice("ChannelEntry.table", self.table, tuple(CHANNEL_TABLES))
        _choice("ChannelEntry.metric", self.metric, METRIC_ROWS)
        for name in ("ours", "tuned"):
            v = getattr(self, name)
            if not (isinstance(v, Measure) or (name == "tuned" and v is None)):
                raise TypeError(f"ChannelEntry.{name} must be a Measure"
                                + (" or None" if name == "tuned" else "")
                                + f", got {type(v).__name__} {v!r}")

    @classmethod
    def from_mapping(cls, d: Mapping) -> "ChannelEntry":
        """An entry from a mapping with the same keys; ``ours`` and ``tuned`` may be
        numbers (or None for ``tuned``) instead of :class:`Measure`.

        Parameters
        ----------
        d : Mapping
            Keys ``table``, ``channel``, ``column``, ``metric``, ``thesis``,
            ``ours`` and optionally ``tuned``.

        Returns
        -------
        ChannelEntry
        """
        def measure(name, v):
            if v is None or isinstance(v, Measure):
                return v
            return Measure(_real(f"{name}", v))

        return cls(d["table"], d["channel"], d["column"], d["metric"], d["thesis"],
                   measure("ours", d["ours"]), measure("tuned", d.get("tuned")))

    @property
    def law(self) -> str:
        """The section of the table: ``"pid"``, ``"backstepping"`` or ``"smc"``."""
        return CHANNEL_TABLES[self.table][0]

    @property
    def distance(self) -> float:
        """:func:`~quadctl.thesis.readings.distance` of ours to the thesis's (1 if unstable)."""
        return _distance(self.ours.cell(), self.thesis, self.metric, self.channel)


@dataclass(frozen=True)
class GainSetCost:
    """The eq 5.1 cost of one PID gain set on the 15-degree scenario.

    Attributes
    ----------
    label : str
        The gain set's name in the report (``"thesis APSO"``).
    source : {"thesis", "quadctl"}
        Table 5.5's gains, or quadctl's tuning.
    method : str
        How the gains were found: ``"trial_and_error"``, ``"pso"`` or ``"apso"``.
    cost : float
        Eq 5.1 integrated over the run [-]; ``inf`` if it diverged.
    """

    label: str
    source: str
    method: str
    cost: float

    def __post_init__(self):
        _choice("GainSetCost.source", self.source, SOURCES)
        object.__setattr__(self, "cost", _real("GainSetCost.cost", self.cost))


@dataclass(frozen=True)
class MassRun:
    """One run of the PID's mass uncertainty (controllers designed for 650 g).

    Attributes
    ----------
    label : str
        The gain set's name (``"thesis APSO"``).
    source : {"thesis", "quadctl"}
    method : str
        ``"trial_and_error"``, ``"pso"`` or ``"apso"``.
    mass : float
        The plant's mass [kg].
    cost : float
        Eq 5.1 over the run [-]; ``inf`` if it diverged.
    diverged : bool
    z_settling : Measure
        Altitude settling time [s].
    z_overshoot : Measure
        Altitude overshoot [%].
    z_error : Measure
        Altitude steady-state error [m].
    roll_settling : Measure
        Roll settling time [s].
    """

    label: str
    source: str
    method: str
    mass: float
    cost: float
    diverged: bool
    z_settling: Measure
    z_overshoot: Measure
    z_error: Measure
    roll_settling: Measure

    def __post_init__(self):
        _choice("MassRun.source", self.source, SOURCES)
        for name in ("mass", "cost"):
            object.__setattr__(self, name, _real(f"MassRun.{name}", getattr(self, name)))
        if not self.mass > 0:
            raise ValueError(f"MassRun.mass must be positive [kg], got {self.mass!r}")

    @property
    def mass_label(self) -> str:
        """The mass as the report names it (``"550 g"``)."""
        return f"{1000 * self.mass:.0f} g"


@dataclass(frozen=True)
class RotorDemand:
    """One PID gain set's rotor demand (ideal actuators) and its run on limited rotors.

    Attributes
    ----------
    label : str
        The gain set's name (``"quadctl APSO, limited rotors"``).
    source : {"thesis", "quadctl"}
    peak : float
        Largest rotor speed the ideal-actuator run's wrench needs [rad/s].
    limit : float
        The rotor-speed limit of the limited run [rad/s].
    cost : float
        Eq 5.1 of the limited run [-]; ``inf`` if it diverged.
    diverged : bool
        Whether the limited run diverged.
    saturated_fraction : float
        Share of the limited run's samples with a rotor at a limit [0-1].
    settling : tuple of Measure
        Settling time [s] of each channel of the limited run (roll, pitch,
        yaw, altitude).
    on_bounds : tuple of str or None
        Tuned gains within 0.1 % of a bound of the search space
        (``"roll_kp = 100"``); None for the thesis's gain sets.
    """

    label: str
    source: str
    peak: float
    limit: float
    cost: float
    diverged: bool
    saturated_fraction: float
    settling: tuple
    on_bounds: tuple | None = None

    def __post_init__(self):
        _choice("RotorDemand.source", self.source, SOURCES)
        for name in ("peak", "limit", "cost", "saturated_fraction"):
            object.__setattr__(self, name, _real(f"RotorDemand.{name}", getattr(self, name)))
        object.__setattr__(self, "settling", _measures("RotorDemand.settling", self.settling))

    @property
    def share(self) -> float:
        """The peak demand as a share of the limit [0-1 and beyond]."""
        return self.peak / self.limit


@dataclass(frozen=True)
class RunOutcome:
    """How one run of a law section (``"<law> scenarios"``) or of the comparison ends.

    Attributes
    ----------
    label : str
        The run's name in its table: the controller (``"PID (APSO gains)"``)
        in the comparison, ``"15°, thesis gains"`` in a law section.
    law : {"pid", "backstepping", "smc"}
    gains : {"thesis", "quadctl"}
        The thesis's gains, or quadctl's tuning.
    scenario : str
        The scenario's name in the report (``"55°, 550 g"``).
    tilt : float
        Initial roll, pitch and yaw [deg].
    mass : float or None
        The plant's mass [kg] when it is not the nominal one.
    disturbed : bool
        Whether the scenario has the disturbance pulses.
    outcome : quadctl.thesis.findings.Outcome
        Recovers, or what the run does instead.
    settling : tuple of Measure
        Settling time [s] of roll, pitch, yaw and altitude.
    overshoot : tuple of Measure
        Overshoot [%] of roll, pitch, yaw and altitude.
    cost : float
        Eq 5.1 over the run [-]; ``inf`` if it diverged.
    diverged : bool
    saturated_fraction : float
        Share of the samples with a rotor at a limit [0-1].
    actuators : str or None
        The comparison's actuator model (``"ideal"``, ``"limited"``,
        ``"limited, priority"``, ``"ideal, exact dynamics"``); None in a law
        section.
    variant : bool
        quadctl's variant of the law (:data:`~quadctl.thesis.readings.QUADCTL_VARIANTS`)
        rather than the reading the study uses.
    """

    label: str
    law: str
    gains: str
    scenario: str
    tilt: float
    mass: float | None
    disturbed: bool
    outcome: object
    settling: tuple
    overshoot: tuple
    cost: float
    diverged: bool
    saturated_fraction: float
    actuators: str | None = None
    variant: bool = False

    def __post_init__(self):
        _choice("RunOutcome.law", self.law, LAW_KEYS)
        _choice("RunOutcome.gains", self.gains, SOURCES)
        if not isinstance(getattr(self.outcome, "kind", None), str):
            raise TypeError(f"RunOutcome.outcome must be an Outcome "
                            f"(quadctl.thesis.findings), got {self.outcome!r}")
        for name in ("tilt", "cost", "saturated_fraction"):
            object.__setattr__(self, name, _real(f"RunOutcome.{name}", getattr(self, name)))
        if self.mass is not None:
            object.__setattr__(self, "mass", _real("RunOutcome.mass", self.mass))
        for name in ("settling", "overshoot"):
            object.__setattr__(self, name, _measures(f"RunOutcome.{name}", getattr(self, name)))

    @property
    def recovered(self) -> bool:
        """Whether the run recovers (every channel settles in its band)."""
        return self.outcome.kind == "recovers"


@dataclass(frozen=True)
class TableDistance:
    """How far one published table is from ours (the distance summary's row).

    Attributes
    ----------
    table : str
        The thesis's table (``"5.11"``).
    channel : str
        Its channel's state name.
    mean, max : float
        Mean and largest per-entry distance (:func:`~quadctl.thesis.readings.distance`), in [0, 1].
    worst : ChannelEntry
        The entry of the largest distance (the first such).
    why : str
        Why the section's numbers differ from the thesis's.
    """

    table: str
    channel: str
    mean: float
    max: float
    worst: ChannelEntry
    why: str


@dataclass(frozen=True)
class Finding:
    """One finding of the report, by id (a row of ``tables/findings.csv``).

    Attributes
    ----------
    id : str
        Stable name for scripts (``"pid_lowest_cost"``).
    claim : str
        The finding in words.
    value : str
        What it found, as one word or a short list.
    """

    id: str
    claim: str
    value: str
