"""The chapter-5 study as sections that return data.

Each ``section_*`` function runs one section of the thesis's chapter 5
through the public API and returns a frozen :class:`Section`: the numbers it
measured as frozen records (:mod:`quadctl.thesis.records`,
:attr:`Section.distance_rows` and :attr:`Section.records`), its tables
(:class:`~quadctl.Table`, views built from the records), figures
(matplotlib ``Figure``), simulation runs, tuning results and findings as
plain values, and the order in which a report shows them
(:attr:`Section.content`).  Sections write no files and
print nothing (progress, if asked for, goes through one reporter);
:mod:`quadctl.thesis.report` renders them.

==============================  ==================================================
:func:`section_pid`             5.1: Tables 5.1-5.5, Figures 5.1-5.8
:func:`section_backstepping`    5.2: Tables 5.6-5.10, Figures 5.9-5.20
:func:`section_smc`             5.3: Tables 5.11-5.15, Figures 5.21-5.32
:func:`section_comparison`      5.4: the three laws, ideal and limited actuators
:func:`section_embedded`        beyond the thesis: each law's cost as C code
:func:`.beyond.section_beyond`  beyond the thesis: which law works where
:func:`section_distance`        how far every published number is from ours
:func:`section_findings`        the findings, each derived from the records
==============================  ==================================================

Examples
--------
>>> from quadctl.thesis.study import StudyConfig, distance
>>> StudyConfig.make(quick=True).pid_budget
(10, 8)
>>> distance(1.0, 1.0)
0.0
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from .._progress import Progress
from ..channels import ANGLE_CHANNELS, ATTITUDE_ALTITUDE, channel, state_names
from ..controllers.pid import PID, PIDGains
from ..params import QuadrotorParams
from ..simulation import simulate, simulate_batch
from ..stepresponse import stepinfo
from ..tables import APPROX_ZERO, Table, compare
from ..tuning import tune
from .findings import OVERSHOOT_ZERO, recovery_outcome
from .published import CHANNEL_TABLES, GAIN_TABLES, METRIC_ROWS
from .readings import (FLOORS, QUADCTL_VARIANTS, REPRODUCTION, SSE_TOL, TIE,
                       chosen, distance, rank_readings, ranking_table)
from .records import (ChannelEntry, Finding, GainSetCost, MassRun, Measure, RotorDemand,
                      RunOutcome, TableDistance)
from .scenarios import (PULSE, REALISTIC_OMEGA_MAX, ROLL_TORQUE, THESIS_PARAMS, Z_FORCE,
                        study_nmpc, study_scenario, thesis_model)

__all__ = [
    "StudyConfig", "Block", "Section", "PIDSection", "LawSection", "ComparisonSection",
    "FindingsSection", "section_pid", "section_backstepping", "section_smc",
    "section_comparison", "section_embedded", "section_distance", "section_findings",
    "distance", "tune_scenario", "slug", "PID_SPACE", "FLOORS", "SSE_TOL", "OVERSHOOT_FREE",
    "ROW_NAME", "PID_METHODS", "StudyInterrupted", "completed_tuning", "flown_readings",
]

ROW_NAME = {"SettlingTime": "Settling time (s)", "RiseTime": "Rise time (s)",
            "Overshoot": "Overshoot (%)", "SteadyStateError": "Steady-state error"}
"""Row label of each step metric in the report's tables."""
PID_METHODS = {"Trial and error": "trial_and_error", "Standard PSO": "pso", "Adaptive PSO": "apso"}
"""Column of Tables 5.1-5.5 -> the :meth:`quadctl.PID.preset` of its gains."""
OVERSHOOT_FREE = 1.0
"""Overshoot [%] below which a response counts as having "no overshoot"."""
PID_WORDS = {"trial_and_error": "T&E", "pso": "PSO", "apso": "APSO"}
""":meth:`quadctl.PID.preset` name -> the words of the report's labels."""

PID_SPACE = {
    **{f"{c}_kp": (0.0, 100.0) for c in ATTITUDE_ALTITUDE},
    **{f"{c}_ki": (0.0, 20.0) for c in ATTITUDE_ALTITUDE},
    **{f"{c}_kd": (0.0, 30.0 if c == "yaw" else 60.0) for c in ATTITUDE_ALTITUDE},
}
"""Search space of the PID tunings (the gains of the reading used; with the
acceleration output they are accelerations per unit error, so the fastest
closed-loop pole is about ``Kd``; with the wrench output about ``Kd l / Ixx``
for roll and ``Kd / Izz`` for yaw).  The derivative bounds keep that pole
inside RK4's stability region at 1 ms, so every candidate is judged by its
physics, not by the integrator."""

_STATES = state_names()  # the thesis's four channels, as result keys

_THESIS_OPTIONS = {"pso": {"c1": 2.0, "c2": 2.0, "w": 1.0}, "apso": {"variant": "thesis"}}
"""Optimizer options of the study's tunings as section 5.1 describes them: the
standard PSO with ``c1 = c2 = 2`` and a constant inertia weight of 1, and the
thesis's own adaptive PSO (eq 4.5), whatever :func:`quadctl.pso` and
:func:`quadctl.apso` default to."""


def tune_scenario():
    """The scenario of every tuning: 15 degrees over 10 s.

    The evaluation runs last 15 s, so that settling times beyond 10 s (Table
    5.1's 11.1 s) can be measured.

    Examples
    --------
    >>> tune_scenario().t_final
    10.0
    """
    return study_scenario(15, t_final=10.0)


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a tuning inside a section: the section does not go on
    with best-so-far gains.

    Attributes
    ----------
    key : str
        The tuning's key, as in ``Study.tunings`` (``"pid_pso"``, ``"smc"``...).
    what : str
        What was cut short, for the report (``"PID pso tuning"``).
    tuning : TuningResult
        The interrupted tuning (``interrupted=True``, best gains so far).
    """

    def __init__(self, key: str, what: str, tuning):
        super().__init__(what)
        self.key, self.what, self.tuning = key, what, tuning


def completed_tuning(result, key: str, what: str):
    """``result`` itself if its tuning ran to the end; :class:`StudyInterrupted` if
    Ctrl-C stopped it (``result.interrupted``).

    Parameters
    ----------
    result : TuningResult
    key, what : str
        As :class:`StudyInterrupted`.

    Returns
    -------
    TuningResult

    Raises
    ------
    StudyInterrupted
        If ``result.interrupted``.
    """
    if getattr(result, "interrupted", False):
        raise StudyInterrupted(key, what, result)
    return result


# ----------------------------------------------------------------------------
# configuration and section types
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class StudyConfig:
    """Budgets of one reproduction run.

    Attributes
    ----------
    quick : bool
        CI budget: small swarms, few iterations.
    seed : int
        Seed of every tuning (PSO, APSO).
    jobs : int or None
        Threads for batch simulations (and, in :func:`~quadctl.thesis.report.reproduce`,
        processes of the reading studies).
    pid_budget, law_budget : tuple of int
        ``(popsize, maxiter)`` of the PID tunings and of the SMC/backstepping tunings.

    Examples
    --------
    >>> StudyConfig.make(quick=True, seed=1)
    StudyConfig(quick=True, seed=1, jobs=None, pid_budget=(10, 8), law_budget=(8, 4))
    """

    quick: bool = False
    seed: int = 2019
    jobs: int | None = None
    pid_budget: tuple = (30, 100)
    law_budget: tuple = (20, 40)

    def __post_init__(self):
        for name in ("pid_budget", "law_budget"):
            b = getattr(self, name)
            if not (isinstance(b, tuple) and len(b) == 2
                    and all(isinstance(v, int) and v > 0 for v in b)):
                raise ValueError(f"{name} must be a tuple (popsize, maxiter) of positive ints, "
                                 f"got {b!r}")
        if self.jobs is not None and (not isinstance(self.jobs, int) or self.jobs < 1):
            raise ValueError(f"jobs must be a positive int or None, got {self.jobs!r}")

    @classmethod
    def make(cls, quick=False, seed=2019, jobs=None):
        """The full budget, or the quick one (CI: under a minute).

        Parameters
        ----------
        quick : bool
            Swarms of 10 particles x 8 iterations (PID) and 8 x 4 (SMC,
            backstepping) instead of 30 x 100 and 20 x 40.
        seed : int
        jobs : int, optional

        Returns
        -------
        StudyConfig
        """
        if quick:
            return cls(True, seed, jobs, (10, 8), (8, 4))
        return cls(False, seed, jobs)


class Block(NamedTuple):
    """One item of a section's content: ``kind`` is ``"text"`` (Markdown),
    ``"table"`` or ``"figure"`` (``value`` then names an entry of the
    section's tables or figures)."""

    kind: str
    value: str


def _text(s):
    return Block("text", s)


def _tab(name):
    return Block("table", name)


def _fig(name):
    return Block("figure", name)


@dataclass(frozen=True, kw_only=True)
class Section:
    """What one section of the study found.

    Attributes
    ----------
    key : str
        Short name (``"pid"``, ``"smc"``...).
    title : str
        Heading in the report.
    content : tuple of Block
        What the report shows, in order.
    tables : Mapping
        Name -> :class:`~quadctl.Table` (the report writes each as
        ``tables/<slug(name)>.csv``).
    figures : Mapping
        Name -> matplotlib ``Figure``.
    findings : Mapping
        Structured results (numbers, strings, lists) by name.
    distance_rows : tuple of ChannelEntry
        Every published number of the section with ours
        (:class:`~quadctl.thesis.records.ChannelEntry`); the channel tables
        are built from them.
    records : tuple
        The other numbers the section measured, as frozen records of
        :mod:`quadctl.thesis.records` (:class:`~quadctl.thesis.records.RunOutcome`,
        :class:`~quadctl.thesis.records.GainSetCost`...); its other tables
        are built from them, and the findings read them (never the tables).
    """

    key: str
    title: str
    content: tuple = ()
    tables: Mapping = field(default_factory=dict)
    figures: Mapping = field(default_factory=dict)
    findings: Mapping = field(default_factory=dict)
    distance_rows: tuple = ()
    records: tuple = ()

    def __repr__(self):
        return (f"<{type(self).__name__} {self.key!r}: {len(self.tables)} tables, "
                f"{len(self.figures)} figures>")

    def records_of(self, kind) -> tuple:
        """The section's records of one type.

        Parameters
        ----------
        kind : type
            A record type of :mod:`quadctl.thesis.records` (``RunOutcome``...).

        Returns
        -------
        tuple

        Examples
        --------
        >>> from quadctl.thesis.records import Finding
        >>> s = Section(key="x", title="X", records=(Finding("a", "A", "yes"),))
        >>> s.records_of(Finding)[0].value
        'yes'
        """
        if not isinstance(kind, type):
            raise TypeError(f"kind must be a record type, got {kind!r}")
        return tuple(r for r in self.records if isinstance(r, kind))


@dataclass(frozen=True, kw_only=True)
class PIDSection(Section):
    """Section 5.1.

    Attributes
    ----------
    gravity : str
        The gravity compensation of the PID reading used.
    reading : Mapping
        The PID reading used (:class:`~quadctl.PID` options), the first of
        the reading ranking (:mod:`quadctl.thesis.readings`).
    reading_distance : Mapping
        Reading label -> mean distance to Tables 5.1-5.4.
    rotor_demand : Mapping
        Gain set -> peak rotor speed its 15-degree run demands [rad/s].
    runs : Mapping
        Label -> SimulationResult of the 15-degree scenario (the thesis's
        gains and quadctl's).
    stepinfo : Mapping
        Label -> channel -> StepInfo.
    tunings : Mapping
        ``"pso"``, ``"apso"`` -> TuningResult.
    costs : Mapping
        Label -> eq 5.1 cost on the 15-degree scenario.
    mass_runs : Mapping
        ``(label, mass)`` -> SimulationResult.
    """

    gravity: str = "tilt"
    reading: Mapping = field(default_factory=dict)
    reading_distance: Mapping = field(default_factory=dict)
    rotor_demand: Mapping = field(default_factory=dict)
    runs: Mapping = field(default_factory=dict)
    stepinfo: Mapping = field(default_factory=dict)
    tunings: Mapping = field(default_factory=dict)
    costs: Mapping = field(default_factory=dict)
    mass_runs: Mapping = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class LawSection(Section):
    """Sections 5.2 (backstepping) and 5.3 (sliding mode).

    Attributes
    ----------
    tuning : TuningResult
        quadctl's APSO tuning of the law's gains.
    runs : Mapping
        ``"15"``, ``"55"``, ``"unc"`` -> label -> SimulationResult.
    stepinfo : Mapping
        ``"thesis"``, ``"ours"`` -> channel -> StepInfo (the 15-degree scenario).
    reading : quadctl.thesis.readings.Reading
        The law's reading used, the pick of its reading ranking.
    """

    tuning: Any = None
    runs: Mapping = field(default_factory=dict)
    stepinfo: Mapping = field(default_factory=dict)
    reading: Any = None


@dataclass(frozen=True, kw_only=True)
class ComparisonSection(Section):
    """Section 5.4.

    Attributes
    ----------
    runs : Mapping
        ``(actuators, scenario, controller)`` -> SimulationResult.
    pid_55 : Mapping
        Actuators -> status of the PID on the 55-degree scenario
        (:func:`~quadctl.thesis.findings.recovery_outcome` as text: ``"recovers"``,
        ``"saturated and falling (t = ...)"``, ``"unstable (t = ...)"``...).
    """

    runs: Mapping = field(default_factory=dict)
    pid_55: Mapping = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class FindingsSection(Section):
    """The claims of the report.

    Attributes
    ----------
    claims : Mapping
        Claim id -> value (as in ``tables/findings.csv``; the section's
        records are the :class:`~quadctl.thesis.records.Finding` s).
    """

    claims: Mapping = field(default_factory=dict)


# ----------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------
def slug(s: str) -> str:
    """A file-name-safe form of a table or figure name.

    Examples
    --------
    >>> slug("Figures 5.1-5.4 PID 15 deg")
    'figures_5_1_5_4_pid_15_deg'
    """
    return re.sub(r"[^a-z0-9]+", "_", s.lower()).strip("_")


def _fmt(v, digits=3):
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if v == 0:
        return "0"
    return f"{v:.{digits}g}"


def _title(ch):
    """"Roll angle (φ)": the channel's title with its symbol in parentheses."""
    words, symbol = channel(ch).title.rsplit(" ", 1)
    return f"{words} ({symbol})"


def _symbol(ch):
    return channel(ch).title.rsplit(" ", 1)[1]


def _words(options):
    """A law's options as ``"name=value, ..."`` (the readings tables' form)."""
    return ", ".join(f"{k}={v}" for k, v in options.items())


def _approx_rows(ch):
    """Table.approx_zero of a step-metric table of channel ``ch`` (rows = metrics)."""
    unit = " (deg)" if channel(ch).is_angle else " (m)"
    return {ROW_NAME["SteadyStateError"] + unit: SSE_TOL["angle" if channel(ch).is_angle else "z"],
            ROW_NAME["Overshoot"]: OVERSHOOT_ZERO}


_APPROX_NOTE = (f"≈ 0: a steady-state error within {SSE_TOL['angle']:g}° / "
                f"{SSE_TOL['z'] * 100:g} cm (the thesis's 'approx. 0'), an overshoot below "
                f"{OVERSHOOT_ZERO:g} %.")


def _infos(results):
    return {lab: stepinfo(r) for lab, r in results.items()}


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


# ----------------------------------------------------------------------------
# Section 5.1: PID
# ----------------------------------------------------------------------------
def _peak_rotor_demand(result, params):
    """Largest rotor speed [rad/s] the run's wrench command needs (inverse
    mixer of eq 3.27, no clipping; a negative squared speed counts as 0)."""
    from ..model import mixer_matrix

    minv = np.linalg.inv(mixer_matrix(params.Kf, params.Km))
    sq = np.asarray(result.u, dtype=float) @ minv.T
    return float(np.sqrt(max(float(np.max(sq)), 0.0)))


def _on_bounds(gains, space, rel=1e-3):
    """Names of the gains within ``rel`` of their search-space bound."""
    out = []
    for name, (lo, hi) in space.items():
        v = getattr(gains, name)
        tol = rel * (hi - lo)
        if v <= lo + tol or v >= hi - tol:
            out.append(f"{name} = {v:g}")
    return out


def _row_label(metric, ch):
    """A metric's row label in a channel table (the steady-state error with its unit)."""
    unit = ""
    if metric == "SteadyStateError":
        unit = " (deg)" if channel(ch).is_angle else " (m)"
    return ROW_NAME[metric] + unit


def _entries_of(tab, entries):
    """Table ``tab``'s entries: metric -> column -> ChannelEntry, in the entries' order."""
    out = {}
    for e in entries:
        if e.table == tab:
            out.setdefault(e.metric, {})[e.column] = e
    return out


def _pid_channel_table(tab, entries) -> Table:
    """Tables 5.1-5.4 from their entries: three columns per thesis cell."""
    _sec, ch, _pub = CHANNEL_TABLES[tab]
    cols = []
    for col in PID_METHODS:
        cols += [f"{col}: thesis", f"{col}: thesis gains, quadctl",
                 f"{col}: quadctl-tuned" if col != "Trial and error" else f"{col}: (not tuned)"]
    rows = []
    for metric, by_col in _entries_of(tab, entries).items():
        cells = [_row_label(metric, ch)]
        for col in PID_METHODS:
            e = by_col[col]
            cells += [e.thesis, e.ours.cell(), e.tuned.cell() if e.tuned is not None else "—"]
        rows.append(cells)
    return Table(
        ["", *cols], rows, title=f"Table {tab}: {_title(ch)}, PID",
        caption=f"Table {tab} — {_title(ch)}, 15° → 0 (z 3 → 4 m); 2 % settling band, "
                "10-90 % rise; thesis | Table 5.5 gains on quadctl's model | gains tuned "
                "by quadctl. " + _APPROX_NOTE, approx_zero=_approx_rows(ch))


def _pid_costs_table(costs) -> Table:
    """Table ``"pid costs"`` from :class:`~quadctl.thesis.records.GainSetCost` records."""
    return Table(["gains", "cost (eq 5.1, 15 s)"], [[c.label, c.cost] for c in costs],
                 title="PID costs", fmt=".6g")


def _mass_table(runs, t_final) -> Table:
    """Table ``"pid mass uncertainty"`` from :class:`~quadctl.thesis.records.MassRun` records."""
    rows = [[r.label, r.mass_label, "unstable" if r.diverged else _fmt(r.cost, 4),
             r.z_settling.cell(), r.z_overshoot.cell(), r.z_error.cell(),
             r.roll_settling.cell()] for r in runs]
    return Table(
        ["gains", "mass", "cost", "z settling (s)", "z overshoot (%)",
         "z steady-state error (m)", "roll settling (s)"], rows,
        title="PID with model uncertainty (figures 5.5-5.8)",
        caption=f"Plant mass 650/600/550 g, controllers designed for 650 g; cost: eq 5.1 over "
                f"{t_final:g} s. " + _APPROX_NOTE,
        approx_zero=(None, None, None, None, OVERSHOOT_ZERO, SSE_TOL["z"], None))


def _rotor_table(demands, t_final) -> Table:
    """Table ``"pid rotor demand"`` from :class:`~quadctl.thesis.records.RotorDemand` records."""
    rows = []
    for r in demands:
        bounds = (", ".join(r.on_bounds) if r.on_bounds else
                  ("none" if r.source == "quadctl" else "—"))
        rows.append([r.label, r.peak, f"{100 * r.peak / r.limit:.0f}",
                     "unstable" if r.diverged else _fmt(r.cost, 4),
                     f"{100 * r.saturated_fraction:.1f}", *[m.cell() for m in r.settling],
                     bounds])
    return Table(
        ["gains", "peak rotor demand, ideal (rad/s)", "% of limit",
         f"cost (eq 5.1, {t_final:g} s), limited rotors",
         "saturated samples (%)", *[f"{_symbol(c)} settling, limited (s)" for c in _STATES],
         "gains on a search bound"], rows, title="PID: rotor demand and limited rotors",
        caption=f"Limit: {REALISTIC_OMEGA_MAX} rad/s per rotor (thrust-to-weight 2, "
                f"sqrt(2) x hover). Search space: Kp in {PID_SPACE['roll_kp']}, Ki in "
                f"{PID_SPACE['roll_ki']}, Kd in {PID_SPACE['roll_kd']} "
                f"(yaw Kd in {PID_SPACE['yaw_kd']}). Peak demand: the largest rotor speed "
                "the ideal-actuator run's wrench needs (inverse mixer), 15° scenario.")


RISE_FACTOR = math.acos(0.1) - math.acos(0.9)
"""``omega_n`` times the 10-90 % rise of an undamped oscillator released from rest
(``cos(omega_n t)`` from 0.9 to 0.1 of its start): 1.0197."""


def undamped_rise(preset: str, channel_name: str = "pitch", options=None, *, model=None,
                  scenario=None) -> float:
    """The fastest 10-90 % rise a PID preset's proportional gain allows on a channel:
    the rise with the channel's damping and integral gains set to zero.

    Damping only slows the first passage of a released oscillator, and the thesis's
    integral gains are small, so no damping reading of a gain set rises faster than its
    undamped loop; on the acceleration-output reading (``theta'' = u``) that loop is
    ``e'' = -Kp e``, whose rise is ``RISE_FACTOR / sqrt(Kp)`` (0.263 s for Table 5.5's
    trial-and-error pitch ``Kp = 15``).

    Parameters
    ----------
    preset : str
        A :data:`~quadctl.controllers.pid.PID_PRESETS` name.
    channel_name : str
        The channel whose ``kd`` and ``ki`` are zeroed.
    options : mapping, optional
        The PID reading (:class:`~quadctl.PID` keywords); default the study's.
    model, scenario : optional
        Default the study's: ``thesis_model(ideal_actuators=True)``, the 15-degree run.

    Returns
    -------
    float
        The ``RiseTime`` [s] of the channel (MATLAB ``stepinfo``), ``nan`` if it
        never rises.

    Examples
    --------
    >>> round(undamped_rise("trial_and_error"), 3)
    0.263
    """
    opts = dict(REPRODUCTION["pid"].law_options() if options is None else options)
    c = channel(channel_name)
    g = PIDGains.preset(preset)
    ctrl = PID(g.replace(**{f"{c.name}_kd": 0.0, f"{c.name}_ki": 0.0}), **opts)
    r = simulate(model or thesis_model(ideal_actuators=True), ctrl,
                 (scenario or study_scenario(15)).replace(t_final=2.0))
    return float(r.stepinfo()[c.state].RiseTime)


def section_pid(config: StudyConfig | None = None, *, progress=None,
                workers=None) -> PIDSection:
    """Section 5.1: the thesis's three PID gain sets, quadctl's PSO/APSO tunings,
    the mass uncertainty, and eqs 4.7-4.10 as printed.

    Parameters
    ----------
    config : StudyConfig, optional
        Budgets and seed (default: the full study).
    progress : bool or quadctl._progress.Progress, optional
        Progress messages on stderr (default: none).
    workers : executor, pool or Dask client, optional
        Where the reading study scores the readings
        (:func:`~quadctl.thesis.readings.rank_readings`; default: here).

    Returns
    -------
    PIDSection
        Tables ``"table 5.1"``-``"table 5.5"``, ``"pid costs"``,
        ``"pid mass uncertainty"``, ``"pid as printed"``.

    Examples
    --------
    >>> from quadctl.thesis.study import StudyConfig, section_pid
    >>> s = section_pid(StudyConfig.make(quick=True))     # doctest: +SKIP
    >>> s.gravity, s.tables["table 5.1"].to_markdown()    # doctest: +SKIP
    """
    cfg = config or StudyConfig()
    log = Progress.of(progress, "quadctl reproduce")
    model = thesis_model(ideal_actuators=True)
    sc = study_scenario(15)
    tables, figures, findings, drows = {}, {}, {}, []
    # 1. which reading of the thesis's PID reproduces Tables 5.1-5.4 best
    scores = rank_readings("pid", quick=cfg.quick, progress=log, workers=workers)
    used = chosen("pid", scores)
    opts = used.reading.law_options()
    best = opts["gravity"]
    reading_distance = {sc_.reading.label: sc_.distance for sc_ in scores}
    thesis_runs = {p: simulate(model, PID.preset(p, **opts), sc, label=p)
                   for p in PID_METHODS.values()}
    tables["pid readings"] = ranking_table("pid", scores, top=12)
    # the bound on Table 5.2's fast pitch entries: the rise with no damping at all
    findings["pid_pitch_rise_bound"] = {
        col: undamped_rise(p, "pitch", opts, model=model, scenario=sc)
        for col, p in PID_METHODS.items() if col != "Adaptive PSO"}

    # 2. our own tunings (PSO, APSO), seeded
    pop, it = cfg.pid_budget
    tuned = {}
    for method in ("pso", "apso"):
        t0 = time.perf_counter()
        tuned[method] = completed_tuning(tune(
            PID(**opts), PID_SPACE, tune_scenario(), cost="thesis", method=method, model=model,
            popsize=pop, maxiter=it, rng=cfg.seed, workers=cfg.jobs, progress=log.enabled,
            **_THESIS_OPTIONS[method]), f"pid_{method}", f"PID {method} tuning")
        log.write(f"PID {method}: cost {tuned[method].cost:.5g} "
                  f"({pop}x{it}, {time.perf_counter() - t0:.1f} s)")
    ours = {"pso": simulate(model, tuned["pso"].controller, sc, label="ours PSO"),
            "apso": simulate(model, tuned["apso"].controller, sc, label="ours APSO")}
    infos_t = _infos(thesis_runs)
    infos_o = _infos(ours)
    step = {**{p: infos_t[p] for p in PID_METHODS.values()},
            **{f"ours_{p}": infos_o[p] for p in ("pso", "apso")}}

    # 3. Tables 5.1-5.4: three columns per thesis cell
    content = [_text(
        "Reading used: the four loops in negative feedback (`e = r - y`), "
        f"**{used.reading.label}** (the closest of {len(scores)} readings of eqs 4.6-4.10 to "
        f"Tables 5.1-5.4: mean |ln ratio| {used.settling:.3f} (settling), {used.rise:.3f} "
        f"(rise), overshoot {used.overshoot:.2f} pp, mean distance {used.distance:.3f}). "
        "Ideal actuators (the wrench is applied as commanded, as in the thesis)."),
        _tab("pid readings")]
    for tab, (sec, ch, pub) in CHANNEL_TABLES.items():
        if sec != "pid":
            continue
        for row in METRIC_ROWS:
            for col, preset in PID_METHODS.items():
                tp = preset if preset in tuned else None
                drows.append(ChannelEntry(
                    tab, ch, col, row, pub[col][row], Measure.of(infos_t[preset][ch], row, ch),
                    Measure.of(infos_o[tp][ch], row, ch) if tp else None))
        tables[f"table {tab}"] = _pid_channel_table(tab, drows)
        content.append(_tab(f"table {tab}"))

    # Table 5.5: gains
    rows = []
    for ch in ATTITUDE_ALTITUDE:
        for term, j in (("Kp", 0), ("Ki", 1), ("Kd", 2)):
            r = [f"{ch} {term}"]
            for col in PID_METHODS:
                r.append(GAIN_TABLES["5.5"][col][ch][j])
            for m in ("pso", "apso"):
                r.append(getattr(tuned[m].gains, f"{ch}_{term.lower()}"))
            rows.append(r)
    tables["table 5.5"] = Table(
        ["gain", "thesis T&E", "thesis PSO", "thesis APSO", "quadctl PSO", "quadctl APSO"], rows,
        title="Table 5.5: PID gains",
        caption=f"Table 5.5 — PID gains; quadctl's tunings: eq 5.1 integrated over 10 s, "
                f"{pop} particles x {it} iterations, seed {cfg.seed}.")
    runs = {**{f"thesis {PID_WORDS[k]}": v for k, v in thesis_runs.items()},
            **{f"quadctl {PID_WORDS[k]}": v for k, v in ours.items()}}
    cost_records = tuple(GainSetCost(f"{src} {PID_WORDS[k]}", src, k, r.cost)
                         for src, rs in (("thesis", thesis_runs), ("quadctl", ours))
                         for k, r in rs.items())
    costs = {c.label: c.cost for c in cost_records}
    tables["pid costs"] = _pid_costs_table(cost_records)
    content += [_tab("table 5.5"), _text(
        f"Cost (eq 5.1 integrated over {sc.t_final:g} s) of each gain set on the 15° scenario: "
        + ", ".join(f"{k}: {v:.4g}" for k, v in costs.items()) + ".")]

    # figures 5.1-5.4 and convergence
    from ..optimize import plot_convergence
    from ..plot import plot_response

    figures["Figures 5.1-5.4 PID 15 deg"] = plot_response(
        runs, title="Figures 5.1-5.4: PID, 15° → 0, z 3 → 4 m")
    fig, ax = _pyplot().subplots(figsize=(7, 4))
    plot_convergence({f"{m.upper()} (seed {cfg.seed})": tuned[m].optimizer_result
                      for m in ("pso", "apso")}, ax=ax)
    ax.set_title(f"PID tuning: best cost per iteration (eq 5.1 over "
                 f"{tune_scenario().t_final:g} s)")
    figures["PID tuning convergence"] = fig
    content += [_fig("Figures 5.1-5.4 PID 15 deg"), _fig("PID tuning convergence")]

    # 4. mass uncertainty (figures 5.5-5.8)
    masses = (0.65, 0.60, 0.55)
    z, roll = channel("altitude").state, channel("roll").state
    mass_records, unc = [], {}
    for src, method, ctrl in (("thesis", "apso", PID.preset("apso", **opts)),
                              ("thesis", "pso", PID.preset("pso", **opts)),
                              ("thesis", "trial_and_error", PID.preset("trial_and_error", **opts)),
                              ("quadctl", "apso", tuned["apso"].controller)):
        lab = f"{src} {PID_WORDS[method]}"
        rs = simulate_batch(model, ctrl, sc, params=[THESIS_PARAMS.replace(mass=m) for m in masses],
                            labels=[f"{lab}, {1000 * m:.0f} g" for m in masses],
                            workers=cfg.jobs)
        for m, r in zip(masses, rs):
            inf = stepinfo(r)
            unc[(lab, m)] = r
            mass_records.append(MassRun(
                lab, src, method, m, r.cost, r.diverged,
                Measure.of(inf[z], "SettlingTime", z), Measure.of(inf[z], "Overshoot", z),
                Measure.of(inf[z], "SteadyStateError", z),
                Measure.of(inf[roll], "SettlingTime", roll)))
    tables["pid mass uncertainty"] = _mass_table(mass_records, sc.t_final)
    figures["Figures 5.5-5.8 PID mass uncertainty"] = plot_response(
        {f"{1000 * m:.0f} g": unc[("quadctl APSO", m)] for m in masses},
        title="Figures 5.5-5.8: quadctl-tuned APSO PID, plant mass 650/600/550 g")
    content += [_tab("pid mass uncertainty"), _fig("Figures 5.5-5.8 PID mass uncertainty")]
    findings["pid_mass_unstable"] = [f"{r.label} {r.mass_label}" for r in mass_records
                                     if r.diverged]

    # the sign trap: eqs 4.7-4.10 as printed, U = K (y - y_r), are the same loops
    # with every gain negated
    apso = PIDGains.preset("apso")
    printed = PIDGains.from_vector(-apso.to_vector())
    r_printed = simulate(model, PID(printed, **opts), sc, label="eqs 4.7-4.10 as printed")
    tables["pid as printed"] = compare({"Table 5.5 APSO gains, U = K (y - y_r)": r_printed},
                                       channels=roll)
    findings["pid_as_printed_diverged_at"] = (r_printed.t_diverged if r_printed.diverged
                                              else None)
    content += [_text(
        "The loops exactly as eqs 4.7-4.10 print them, `U = Kp (y - y_r) + ...` (the same as "
        "negating every gain), with the APSO gains: "
        + (f"**unstable (t = {r_printed.t_diverged:.3f} s)**" if r_printed.diverged else "stable")
        + "."), _tab("pid as printed")]
    # 5. tunings a real airframe could fly: the same APSO tuning with the rotor speeds
    # limited to a thrust-to-weight ratio of 2 (each rotor clipped), and every gain
    # set's peak rotor demand against that limit
    limited = QuadrotorParams(omega_max=REALISTIC_OMEGA_MAX)
    lim_model = thesis_model(limited)
    t0 = time.perf_counter()
    tuned["apso_limited"] = completed_tuning(tune(
        PID(**opts), PID_SPACE, tune_scenario(), cost="thesis", method="apso", model=lim_model,
        popsize=pop, maxiter=it, rng=cfg.seed, workers=cfg.jobs, progress=log.enabled,
        **_THESIS_OPTIONS["apso"]), "pid_apso_limited", "PID apso tuning with limited rotors")
    log.write(f"PID apso, limited rotors: cost {tuned['apso_limited'].cost:.5g} "
              f"({pop}x{it}, {time.perf_counter() - t0:.1f} s)")
    sets = {**{f"thesis {k}": PID.preset(p, **opts) for k, p in
               (("T&E", "trial_and_error"), ("PSO", "pso"), ("APSO", "apso"))},
            "quadctl PSO": tuned["pso"].controller, "quadctl APSO": tuned["apso"].controller,
            "quadctl APSO, limited rotors": tuned["apso_limited"].controller}
    # the ideal-actuator runs of these gain sets are the runs above (same model, law, scenario)
    ideal = {**{f"thesis {PID_WORDS[k]}": r for k, r in thesis_runs.items()},
             **{f"quadctl {PID_WORDS[k]}": r for k, r in ours.items()}}
    rotor_records = []
    for lab, ctrl in sets.items():
        src = "quadctl" if lab.startswith("quadctl") else "thesis"
        r_ideal = ideal[lab] if lab in ideal else simulate(model, ctrl, sc, label=lab)
        r_lim = simulate(lim_model, ctrl, sc, label=lab)
        inf = stepinfo(r_lim)
        rotor_records.append(RotorDemand(
            lab, src, _peak_rotor_demand(r_ideal, model.params), REALISTIC_OMEGA_MAX,
            r_lim.cost, r_lim.diverged, r_lim.saturation_fraction,
            tuple(Measure.of(inf[c], "SettlingTime", c) for c in _STATES),
            tuple(_on_bounds(ctrl.gains, PID_SPACE)) if src == "quadctl" else None))
    demand = {r.label: r.peak for r in rotor_records}
    tables["pid rotor demand"] = _rotor_table(rotor_records, sc.t_final)
    content += [_text(
        "Tunings a real airframe could fly: quadctl's APSO tuning repeated with each rotor "
        f"limited to {REALISTIC_OMEGA_MAX} rad/s (thrust-to-weight 2); every gain set's peak "
        "rotor demand on ideal actuators against that limit, and the tuned gains that sit on "
        "a bound of the search space."), _tab("pid rotor demand")]
    findings.update(pid_gravity=best, pid_reading=dict(opts),
                    pid_reading_distance=reading_distance, pid_costs=costs,
                    pid_rotor_demand=demand)
    return PIDSection(
        key="pid", title="5.1 PID control (Tables 5.1-5.5, Figures 5.1-5.8)",
        content=tuple(content), tables=tables, figures=figures, findings=findings,
        distance_rows=tuple(drows),
        records=(*cost_records, *mass_records, *rotor_records),
        gravity=best, reading=dict(opts), rotor_demand=demand,
        reading_distance=reading_distance,
        runs={**runs, "eqs 4.7-4.10 as printed": r_printed}, stepinfo=step, tunings=tuned,
        costs=costs, mass_runs=unc)


# ----------------------------------------------------------------------------
# Sections 5.2 / 5.3: the nonlinear laws
# ----------------------------------------------------------------------------
def _law_space(ctrl):
    space = {}
    for n in ctrl.gains_type.names():
        v = getattr(ctrl.gains, n)
        lo, hi = max(v / 20.0, 1e-3), max(v * 20.0, 1.0)
        space[n] = (lo, hi, "log")
    return space


# the derived-law sections: title, tables (of the chosen reading's run), gain table,
# the disturbances of the uncertainty runs (besides study_scenario(55)'s), figures
_LAWS = {
    "backstepping": ("5.2 Backstepping (Tables 5.6-5.10, Figures 5.9-5.20)",
                     ("5.6", "5.7", "5.8", "5.9"), "5.10", {"z_dist_at": 5.0, "roll_dist_at": 7.0},
                     ("5.9-5.12", "5.13-5.16", "5.17-5.20")),
    "smc": ("5.3 Sliding mode control (Tables 5.11-5.15, Figures 5.21-5.32)",
            ("5.11", "5.12", "5.13", "5.14"), "5.15", {},
            ("5.21-5.24", "5.25-5.28", "5.29-5.32")),
}


_MASSES_C = {"650 g": 0.65, "550 g": 0.55}
"""The plant masses [kg] of the law sections' uncertainty runs, by label."""


def _outcome(label, law, gains, scenario, result, *, actuators=None, variant=False,
             infos=None, scenario_name=None) -> RunOutcome:
    """A run's :class:`~quadctl.thesis.records.RunOutcome` (its scenario's tilt,
    mass and pulses read from the Scenario itself)."""
    inf = stepinfo(result) if infos is None else infos
    x0 = scenario.initial_state()
    tilt = round(float(np.rad2deg(x0[channel("roll").index])), 6)
    mass = scenario.params.mass if scenario.params is not None else None
    if mass is not None and mass == QuadrotorParams().mass:
        mass = None
    disturbed = any(d.magnitude != 0 for d in scenario.disturbances)
    return RunOutcome(
        label, law, gains, scenario_name or scenario.name, tilt, mass, disturbed,
        recovery_outcome(result, inf),
        tuple(Measure.of(inf[c], "SettlingTime", c) for c in _STATES),
        tuple(Measure.of(inf[c], "Overshoot", c) for c in _STATES),
        result.cost, result.diverged, result.saturation_fraction,
        actuators=actuators, variant=variant)


def _law_channel_table(tab, entries, scenario_name) -> Table:
    """Tables 5.6-5.9 and 5.11-5.14 from their entries."""
    _sec, ch, pub = CHANNEL_TABLES[tab]
    col = next(iter(pub))
    rows = [[_row_label(metric, ch), e.thesis, e.ours.cell(), e.tuned.cell()]
            for metric, by_col in _entries_of(tab, entries).items() for e in (by_col[col],)]
    return Table(
        ["", "thesis", "thesis gains, quadctl", "quadctl-tuned"], rows,
        title=f"Table {tab}: {_title(ch)}, {col}",
        caption=f"Table {tab} — {_title(ch)}, {col}; {scenario_name}; 2 % settling band, "
                "10-90 % rise. " + _APPROX_NOTE, approx_zero=_approx_rows(ch))


def _scenarios_table(outcomes, col) -> Table:
    """Table ``"<law> scenarios"`` from :class:`~quadctl.thesis.records.RunOutcome` records."""
    rows = [[o.label, str(o.outcome), *[m.cell() for m in o.settling],
             max(m.cell() if not o.diverged else 0 for m in o.overshoot)] for o in outcomes]
    return Table(
        ["run", "status", *[f"{_symbol(c)} settling (s)" for c in _STATES], "max overshoot (%)"],
        rows, title=f"{col}: all scenarios",
        approx_zero=(None, None, None, None, None, None, OVERSHOOT_ZERO))


def _law_section(config, progress, key, workers=None):
    cfg, log = config or StudyConfig(), Progress.of(progress, "quadctl reproduce")
    title, table_numbers, gain_table, uncertain, fig_numbers = _LAWS[key]

    def scen_c(m):
        return study_scenario(55, **uncertain, mass=m)

    from ..plot import plot_response

    tables, figures, drows = {}, {}, []
    # which reading of the law reproduces its tables best
    scores = rank_readings(key, progress=log, workers=workers)
    used = chosen(key, scores)
    ctrl, model, scen_t = used.reading.controller(), used.reading.model(), used.reading.scenario()
    # the section's two runs as it describes them (the figures): 15 degrees with its
    # disturbances, 55 degrees without; the tables follow the reading's run
    scen_a = used.reading.replace(run=15, disturbances="pulses").scenario()
    scen_b = used.reading.replace(run=55, disturbances="none").scenario()
    tables[f"{key} readings"] = ranking_table(key, scores, top=12)
    runs_t = {"thesis gains": simulate(model, ctrl, scen_t, label="thesis gains")}
    pop, it = cfg.law_budget
    t0 = time.perf_counter()
    tuned = completed_tuning(tune(
        ctrl, _law_space(ctrl), tune_scenario(), cost="thesis", method="apso", model=model,
        popsize=pop, maxiter=it, rng=cfg.seed, workers=cfg.jobs, progress=log.enabled,
        **_THESIS_OPTIONS["apso"]), key, f"{key} APSO tuning")
    log.write(f"{key} APSO: cost {tuned.cost:.5g} ({pop}x{it}, {time.perf_counter() - t0:.1f} s)")
    runs_t["quadctl APSO"] = simulate(model, tuned.controller, scen_t, label="quadctl APSO")
    # MATLAB semantics over the whole run, disturbance included where the reading has one
    infos = _infos(runs_t)
    loud = next((s for s in scores if s.reading.disturbed), None)
    why = (f"the best, {scores[0].reading.label}, scores {scores[0].distance:.4f}"
           if scores[0] is not used else "it is the best")
    placed = "" if loud is None else (
        f" Closest disturbed reading (the disturbances' onsets, direction and shape are "
        f"readings; their sizes are assumed, 10 % of the hover thrust): {loud.reading.label}, "
        f"{loud.distance:.4f}.")
    content = [_text(
        f"Reading used: **{used.reading.label}** (mean |ln ratio| {used.settling:.3f} settling, "
        f"{used.rise:.3f} rise, overshoot {used.overshoot:.2f} pp, mean distance "
        f"{used.distance:.4f}; {why}; the law as printed is kept when within {TIE:g} of the "
        f"best).{placed}"),
        _tab(f"{key} readings"), _text(
        f"Scenario of Tables {table_numbers[0]}-{table_numbers[-1]}: {scen_t.name} (the "
        f"reading's run, {'with' if used.reading.disturbed else 'without'} the section's "
        f"disturbances). The figures show the section's two runs as it describes them: "
        f"{scen_a.name}, and {scen_b.name}. Disturbances (the thesis gives none of their "
        f"sizes, shapes or directions; `quadctl.thesis.scenarios`): assumed 10 % of the hover "
        f"thrust, altitude {Z_FORCE:.3g} N, roll {ROLL_TORQUE:.3g} N m, {PULSE} s pulses in "
        f"the figures; their onsets, directions and shape (pulse or step) are readings "
        f"scored in the table above; the metrics cover the whole run.")]
    if key == "smc":
        tables["disturbance estimate"] = _disturbance_table()
        content.append(_tab("disturbance estimate"))
    col = None
    for tab in table_numbers:
        _sec, ch, pub = CHANNEL_TABLES[tab]
        col = next(iter(pub))
        for row in METRIC_ROWS:
            drows.append(ChannelEntry(tab, ch, col, row, pub[col][row],
                                      Measure.of(infos["thesis gains"][ch], row, ch),
                                      Measure.of(infos["quadctl APSO"][ch], row, ch)))
        tables[f"table {tab}"] = _law_channel_table(tab, drows, scen_t.name)
        content.append(_tab(f"table {tab}"))
    g_rows = [[n, getattr(ctrl.gains, n), getattr(tuned.gains, n)] for n in ctrl.gains_type.names()]
    tables[f"table {gain_table}"] = Table(
        ["gain", "thesis (Table " + gain_table + ")", "quadctl APSO"], g_rows,
        title=f"Table {gain_table}: {col} gains",
        caption=f"Table {gain_table} — gains; quadctl's: APSO {pop}x{it}, seed {cfg.seed}, "
                f"eq 5.1 over {tune_scenario().t_final:g} s on the 15° scenario.")
    content.append(_tab(f"table {gain_table}"))
    # figures: 15 deg (A), 55 deg (B), uncertainty (C)
    names = [f"Figures {n} {key} {w}" for n, w in
             zip(fig_numbers, ("15 deg", "55 deg", "uncertainty"))]
    runs_a = runs_t if scen_a == scen_t else {
        lab: simulate(model, c, scen_a, label=lab)
        for lab, c in (("thesis gains", ctrl), ("quadctl APSO", tuned.controller))}
    figures[names[0]] = plot_response(runs_a, title=f"Figures {fig_numbers[0]}: {col}, "
                                                    f"{scen_a.name}")
    runs_b = runs_t if scen_b == scen_t else {
        lab: simulate(model, c, scen_b, label=lab)
        for lab, c in (("thesis gains", ctrl), ("quadctl APSO", tuned.controller))}
    figures[names[1]] = plot_response(runs_b, title=f"Figures {fig_numbers[1]}: {col}, "
                                                    f"{scen_b.name}")
    runs_c = {}
    for lab, m in _MASSES_C.items():
        runs_c[lab] = simulate(model, ctrl, scen_c(m), label=lab)
    figures[names[2]] = plot_response(runs_c, title=f"Figures {fig_numbers[2]}: {col}, 55°, "
                                                    "mass uncertainty and disturbances")
    outcomes = []
    for group, runs, sc_of in (("15°, disturbances", runs_a, lambda k: scen_a),
                               ("55°", runs_b, lambda k: scen_b),
                               ("55° uncertain", runs_c, lambda k: scen_c(_MASSES_C[k]))):
        for k, r in runs.items():
            gains = "quadctl" if k == "quadctl APSO" else "thesis"
            outcomes.append(_outcome(f"{group}, {k}", key, gains, sc_of(k), r))
    tables[f"{key} scenarios"] = _scenarios_table(outcomes, col)
    content += [_tab(f"{key} scenarios"), *map(_fig, names)]
    return LawSection(key=key, title=title, content=tuple(content), tables=tables,
                      figures=figures, distance_rows=tuple(drows), records=tuple(outcomes),
                      tuning=tuned,
                      runs={"15": runs_a, "55": runs_b, "unc": runs_c, "tables": runs_t},
                      stepinfo={"thesis": infos["thesis gains"], "ours": infos["quadctl APSO"]},
                      reading=used.reading,
                      findings={f"{key}_tuned_cost": tuned.cost,
                                f"{key}_reading": used.reading.label})


def section_backstepping(config: StudyConfig | None = None, *, progress=None,
                         workers=None) -> LawSection:
    """Section 5.2: the voltage-level backstepping law, with Table 5.10's gains and tuned.

    Parameters
    ----------
    config : StudyConfig, optional
    progress : bool or quadctl._progress.Progress, optional
    workers : executor, pool or Dask client, optional
        As :func:`section_pid`.

    Returns
    -------
    LawSection
        Tables ``"table 5.6"``-``"table 5.10"`` and ``"backstepping scenarios"``.

    Examples
    --------
    >>> s = section_backstepping(StudyConfig.make(quick=True))   # doctest: +SKIP
    >>> print(s.tables["table 5.6"].to_markdown())               # doctest: +SKIP
    """
    return _law_section(config, progress, "backstepping", workers)


def section_smc(config: StudyConfig | None = None, *, progress=None,
                workers=None) -> LawSection:
    """Section 5.3: the sliding-mode law, with Table 5.15's gains and tuned.

    Parameters
    ----------
    config : StudyConfig, optional
    progress : bool or quadctl._progress.Progress, optional
    workers : executor, pool or Dask client, optional
        As :func:`section_pid`.

    Returns
    -------
    LawSection
        Tables ``"table 5.11"``-``"table 5.15"`` and ``"smc scenarios"``.

    Examples
    --------
    >>> s = section_smc(StudyConfig.make(quick=True))   # doctest: +SKIP
    >>> s.tuning.gains                                  # doctest: +SKIP
    """
    return _law_section(config, progress, "smc", workers)


def _disturbance_table():
    """The disturbance sizes the thesis's settling times would imply, next to those
    used (stated: 10 % of the hover thrust, not these estimates)."""
    from .readings import PULSE_SIZING, estimate_disturbances

    est = estimate_disturbances()
    used = REPRODUCTION["smc"]
    sized = used.replace(run=15, disturbances="pulses") == PULSE_SIZING["smc"]
    est_used = est if sized else estimate_disturbances(smc=used)
    pub = {t: CHANNEL_TABLES[t][2] for t in ("5.9", "5.11")}
    roll_stated = f"Table 5.11: roll settles at {pub['5.11']['Sliding mode']['SettlingTime']} s"
    rows = [["altitude force (N), 7 s, section 5.2",
             f"Table 5.9: altitude settles at {pub['5.9']['Backstepping']['SettlingTime']} s",
             f"{est.z_force:.3g} (backstepping with the 0 V floor and A5 = 10 I, 15 deg, "
             "re-enters its 2 % band then)", f"{Z_FORCE:.3g} (10 % of the weight)"],
            ["roll torque (N m), 7 s, section 5.3", roll_stated,
             f"below {est.roll_torque_max:.2g} (sliding-mode roll as printed, 15 deg, stays "
             "in its band)", f"{ROLL_TORQUE:.3g} (10 % of a rotor's hover thrust at the arm)"]]
    if est_used is not est:
        rows.append(["roll torque (N m), 7 s, section 5.3", roll_stated,
                     f"below {est_used.roll_torque_max:.2g} (sliding mode as reproduced, "
                     f"{used.label}, stays in its band)", f"{ROLL_TORQUE:.3g}"])
    return Table(["disturbance", "what the thesis states", "estimate", "used"], rows,
                 title="Disturbance sizes from the thesis's settling times",
                 caption=f"{PULSE} s rectangular pulses on the 15-degree runs (where the "
                         "sections place them); the thesis's gains (Tables 5.10, 5.15). The "
                         "estimates say what the tables would imply; the sizes used are "
                         "stated from the airframe (10 % of the hover thrust), not fitted to "
                         "them. The reproduction's readings follow the undisturbed runs "
                         "(tables 'backstepping readings', 'smc readings'), so the sizes "
                         "enter the figures of the disturbed runs and the disturbed "
                         "readings, no entry of Tables 5.6-5.9 or 5.11-5.14.")


def flown_readings(readings=None, gravity=None) -> dict:
    """Law -> the :class:`~quadctl.thesis.readings.Reading` the sections after 5.3 fly.

    One reading of each law is flown everywhere: its controller
    (:meth:`Reading.controller`, for the backstepping with the reading's ``A5``)
    and its plant (:meth:`Reading.plant_options`, for the voltage-level
    backstepping the reading's ``supply``), so the comparison, the beyond, the
    digital and the embedded sections fly the law the tables were scored with.

    Parameters
    ----------
    readings : Mapping, optional
        Law -> a :class:`~quadctl.thesis.readings.Reading` of that law (the law
        sections' choice), or the options of the law's reading (as
        :meth:`Reading.law_options`; the sliding mode's may hold ``"sampling"``),
        which then keep :data:`~quadctl.thesis.readings.REPRODUCTION`'s plant
        options (``supply``, ``a5``) where they apply.  Default:
        :data:`~quadctl.thesis.readings.REPRODUCTION`.
    gravity : str, optional
        Overrides the PID reading's gravity compensation.

    Returns
    -------
    dict

    Examples
    --------
    >>> r = flown_readings()["backstepping"]
    >>> r.controller().gains.a5_1, r.plant_options()
    (1.0, {'actuation': 'voltage', 'ideal_actuators': True})
    >>> flown_readings({"backstepping": {"level": "voltage", "z5": "acceleration"}}
    ...                )["backstepping"].label
    'level=voltage, z5=acceleration, supply=unbounded, a5=unit'
    """
    from .readings import Reading

    out = dict(REPRODUCTION)
    for law, o in (readings or {}).items():
        if law not in out:
            raise ValueError(f"readings: unknown law {law!r}; laws are {tuple(out)}")
        if isinstance(o, Reading):
            if o.law != law:
                raise ValueError(f"readings[{law!r}] is a reading of the {o.law} law")
            out[law] = o
            continue
        o, keep = dict(o), REPRODUCTION[law].as_dict
        if law == "backstepping":
            o = {"level": keep["level"], **o}
            if o["level"] == "voltage":
                o.update({k: keep[k] for k in ("supply", "a5") if k not in o})
        out[law] = Reading(law, tuple(o.items()))
    if gravity is not None:
        out["pid"] = out["pid"].replace(gravity=gravity)
    return out


def _reading_options(readings, gravity=None):
    """Law -> constructor options of the reading to use (:func:`flown_readings`)."""
    return {law: dict(r.law_options()) for law, r in flown_readings(readings, gravity).items()}


def _flown_text(flown) -> str:
    """What the section flies as the thesis's backstepping."""
    r = flown["backstepping"]
    g = r.controller().gains
    a5 = f"A5 = diag({g.a5_1:g}, {g.a5_2:g}, {g.a5_3:g}, {g.a5_4:g})"
    if r.plant_options()["actuation"] != "voltage":
        return f"Backstepping flown: the reading {r.label} (the wrench level: no A5, no motors)."
    supply = ("eq 3.24's motors with no supply limit" if r.plant_options()["ideal_actuators"]
              else "eq 3.24's motors with the supply floored at 0 V")
    return (f"Backstepping flown: the reading {r.label} (the law section's choice unless "
            f"given): eqs 4.34-4.40 "
            f"with Table 5.10's A1..A4 and {a5}, on {supply}")


# ----------------------------------------------------------------------------
# Section 5.4: the comparison
# ----------------------------------------------------------------------------
def _comparison_tables(outcomes) -> tuple:
    """Tables ``"comparison"`` (the readings used) and ``"comparison variants"``
    (quadctl's variants) from :class:`~quadctl.thesis.records.RunOutcome` records."""
    rows = {False: [], True: []}
    for o in outcomes:
        rows[o.variant].append([o.actuators, o.scenario, o.label, str(o.outcome),
                                *[m.cell() for m in o.settling],
                                "unstable" if o.diverged else _fmt(o.cost, 4),
                                f"{100 * o.saturated_fraction:.1f}"])
    table = Table(["actuators", "scenario", "controller", "status",
                   *[f"{_symbol(c)} settling (s)" for c in _STATES],
                   f"cost (eq 5.1, {study_scenario(15).t_final:g} s)",
                   "saturated samples (%)"], rows[False], title="5.4 Comparison",
                  caption=f"Ideal: wrench applied as commanded (PID, SMC) / unlimited motor "
                          f"speeds (backstepping, voltage level). Limited: rotor speeds "
                          f"in [0, {REALISTIC_OMEGA_MAX}] rad/s (thrust-to-weight 2), each "
                          f"rotor clipped; 'priority': torques kept and the collective "
                          f"thrust moved into range (wrench-level laws; the voltage-level "
                          f"backstepping sees the same speed limit in both).")
    table_var = Table(table.columns, rows[True], title="5.4 Comparison: quadctl's variants",
                      caption="quadctl's variants of the laws (the PID with the wrench output "
                              "and tilt compensation, the backstepping with z5 in acceleration "
                              "units), same scenarios and actuator models as the comparison.")
    return table, table_var


def section_comparison(config: StudyConfig | None = None, *, gravity: str | None = None,
                       readings=None, progress=None) -> ComparisonSection:
    """Section 5.4: PID vs backstepping vs sliding mode, ideal and limited actuators.

    Parameters
    ----------
    config : StudyConfig, optional
        The full budget adds runs on the exact rigid-body dynamics.
    gravity : str, optional
        Overrides the PID reading's gravity compensation.
    readings : Mapping, optional
        Law (``"pid"``, ``"backstepping"``, ``"smc"``) -> the law's reading, or
        the options of it (:func:`flown_readings`); default
        :data:`quadctl.thesis.readings.REPRODUCTION`.  The backstepping is
        flown with its reading's ``A5`` and, on the ideal rows, its supply.
        quadctl's variants (:data:`~quadctl.thesis.readings.QUADCTL_VARIANTS`)
        run next to them, labelled.
    progress : bool or quadctl._progress.Progress, optional

    Returns
    -------
    ComparisonSection
        Table ``"comparison"``; one figure per actuator model and angle.

    Examples
    --------
    >>> s = section_comparison(StudyConfig.make(quick=True))   # doctest: +SKIP
    >>> s.pid_55                                               # doctest: +SKIP
    """
    from ..plot import plot_response

    cfg = config or StudyConfig()
    limited = QuadrotorParams(omega_max=REALISTIC_OMEGA_MAX)
    scen = {
        "15°": lambda p: study_scenario(15, params=p),
        "55°": lambda p: study_scenario(55, params=p),
        "15°, disturbances": lambda p: study_scenario(15, z_dist_at=5.0, roll_dist_at=7.0,
                                                      params=p),
        "55°, 550 g": lambda p: study_scenario(55, mass=0.55, params=p),
    }
    flown = flown_readings(readings, gravity)
    var = QUADCTL_VARIANTS
    # name -> (the reading: its controller, and on the ideal rows its plant; law, variant?)
    ctrls = {
        "PID (APSO gains)": (flown["pid"], "pid", False),
        "Backstepping": (flown["backstepping"], "backstepping", False),
        "Sliding mode": (flown["smc"], "smc", False),
        "PID (APSO gains), quadctl variant": (var["pid"], "pid", True),
        "Backstepping, quadctl variant": (var["backstepping"], "backstepping", True),
    }
    ctrls = {name: (r.controller(), r, law, variant) for name, (r, law, variant) in ctrls.items()}
    outcomes, all_runs = [], {}
    actuators = {"ideal": (None, dict(ideal_actuators=True)),
                 "limited": (limited, {}),
                 "limited, priority": (limited, dict(allocation="priority"))}
    if not cfg.quick:
        # the thesis's model takes Euler rates for body rates; check the laws on the
        # exact rigid body too (the laws are re-derived from that model)
        actuators["ideal, exact dynamics"] = (None, dict(ideal_actuators=True, fidelity="exact"))
    for act, (p, opts) in actuators.items():
        scs = {sname: mk(p) for sname, mk in scen.items()}
        fidelity = opts.get("fidelity", "thesis")
        flown_runs = {}
        for cname, (ctrl, reading, law, variant) in ctrls.items():
            if p is None:       # ideal: the reading's own plant (its supply)
                model = reading.model(fidelity=fidelity)
            elif reading.plant_options()["actuation"] == "voltage":
                # limited: the supply's range is that of the speed limits
                model = thesis_model(actuation="voltage", fidelity=fidelity)
            else:
                model = thesis_model(**opts)
            # the four scenarios are numbers of one closed loop: one batch, run side by side
            runs = simulate_batch(model, ctrl, list(scs.values()), workers=cfg.jobs,
                                  labels=[cname] * len(scs))
            flown_runs[cname] = dict(zip(scs, runs))
        for sname, sc in scs.items():
            for cname, (ctrl, reading, law, variant) in ctrls.items():
                r = flown_runs[cname][sname]
                all_runs[(act, sname, cname)] = r
                outcomes.append(_outcome(cname, law, "thesis", sc, r, actuators=act,
                                         variant=variant, scenario_name=sname))
    table, table_var = _comparison_tables(outcomes)
    figures = {}
    by_run = {(o.actuators, o.scenario, o.label): o for o in outcomes}
    for act in actuators:
        for sname in ("15°", "55°"):
            runs = {c: all_runs[(act, sname, c)] for c in ctrls}
            ends = {c: by_run[(act, sname, c)].outcome for c in ctrls}
            marks = {c: (o.t, o.kind) for c, o in ends.items()
                     if o.kind in ("saturated and falling", "falling")}
            figures[f"Comparison {sname} {act}"] = plot_response(
                runs, title=f"5.4: {sname} → 0, {act} actuators", marks=marks)
    angles = [channel(c).index for c in ANGLE_CHANNELS if c in ATTITUDE_ALTITUDE]
    z = channel("altitude").state
    lines, pid_55 = [], {}
    for cname in ("PID (APSO gains)", "PID (APSO gains), quadctl variant"):
        for act in actuators:
            r, o = all_runs[(act, "55°", cname)], by_run[(act, "55°", cname)]
            status = str(o.outcome)
            if not o.variant:
                pid_55[act] = status
            who = "quadctl variant" if o.variant else "reading used"
            if o.diverged:
                lines.append(f"- {act}, {who}: **{status}**.")
                continue
            ang = float(np.max(np.abs(np.rad2deg(r.x[-1, angles]))))
            band = {"recovers": "every channel settles in its 2 % band",
                    "settles outside the band": "at rest by the end, but outside its 2 % band",
                    "stable but off": "not diverged, but outside its 2 % band and still moving",
                    }.get(o.outcome.kind,
                          "the altitude is below its band and still falling at the end")
            lines.append(f"- {act}, {who}: **{status}** ({band}); at {r.t[-1]:.0f} s the "
                         f"largest angle error is {ang:.3g}° and the altitude error "
                         f"{abs(r[z][-1] - 4.0):.3g} m.")
    claim = ("The thesis concludes that the PID controller fails to stabilize the quadrotor "
             "outside the linear region (55°). On quadctl's model, with the PID reading used "
             f"({_words(flown['pid'].controller().readings())}) and quadctl's "
             f"variant ({_words(var['pid'].controller().readings())}), per actuator "
             "model:\n"
             + "\n".join(lines))
    flown_text = (_flown_text(flown) + " on the ideal rows; on the limited rows the same law "
                  "on motors whose supply is the range of the rotor-speed limits (0 V to the "
                  "voltage of the top speed). The sliding mode runs continuously.")
    content = [_text(claim), _text(flown_text), _tab("comparison"), _tab("comparison variants"),
               *[_fig(f"Comparison {s} {a}") for a in actuators for s in ("15°", "55°")]]
    return ComparisonSection(key="comparison",
                             title="5.4 Comparison: PID vs backstepping vs sliding mode",
                             content=tuple(content),
                             tables={"comparison": table, "comparison variants": table_var},
                             figures=figures, findings={"pid_55": pid_55},
                             records=tuple(outcomes), runs=all_runs, pid_55=pid_55)


# ----------------------------------------------------------------------------
# beyond the thesis: what each law costs on a flight computer
# ----------------------------------------------------------------------------
def section_embedded(config: StudyConfig | None = None, *, gravity: str | None = None,
                     readings=None, progress=None) -> Section:
    """What each law costs as generated C code (operations, memory, time).

    Parameters
    ----------
    config : StudyConfig, optional
        Unused (the section has no budget); accepted like every section's.
    gravity : str, optional
        Overrides the PID reading's gravity compensation.
    readings : Mapping, optional
        As :func:`section_comparison`.
    progress : bool or quadctl._progress.Progress, optional

    Returns
    -------
    Section
        Table ``"embedded cost"``.

    Examples
    --------
    >>> s = section_embedded()                              # doctest: +SKIP
    >>> print(s.tables["embedded cost"].to_markdown())      # doctest: +SKIP
    """
    from ..controllers.adaptive import AdaptiveBackstepping, IntegralSlidingMode
    from ..controllers.backstepping import Backstepping
    from ..controllers.geometric import Geometric
    from ..embedded import embedded_table

    flown = flown_readings(readings, gravity)
    bs = flown["backstepping"]
    nmpc = study_nmpc()
    t = embedded_table({
        "PID (Table 5.5)": (flown["pid"].controller(), thesis_model()),
        "Sliding mode (Table 5.15)": (flown["smc"].controller(), thesis_model()),
        "Backstepping, wrench level": (Backstepping(level="wrench"), thesis_model()),
        "Backstepping, voltage level (Table 5.10)": (bs.controller(), bs.model()),
        "Integral sliding mode": (IntegralSlidingMode(), thesis_model()),
        "Adaptive backstepping, wrench level": (AdaptiveBackstepping(), thesis_model()),
        "Geometric SE(3) (RotorPy's gains)": (Geometric(), thesis_model()),
        f"NMPC (RTI, N = {nmpc.horizon}, {nmpc.rate:g} Hz), Riccati branch": (nmpc,
                                                                           thesis_model()),
    })
    return Section(
        key="embedded", title="Beyond the thesis: embedded cost of each law",
        content=(_text("The thesis's future work asks what each law would cost on a "
                       "microcontroller. Each law is one CasADi expression, so its generated "
                       "code can be counted exactly (gains and parameters as constants, after "
                       "common-subexpression elimination); the time is that of the compiled "
                       "code on the machine that ran this report. "
                       + _flown_text(flown) + " (the voltage-level row). The NMPC is the "
                       "exception: its step calls a QP solver, whose iterations have no fixed "
                       "count, so its operations are those of the branch it takes when no "
                       "rotor limit binds (the QP's Riccati recursion, no solver), its memory "
                       "and code the whole step's, the solver's included, and its time one "
                       "sample at hover, warm started; it runs once per sample "
                       f"({nmpc.rate:g} Hz), the other laws at every step of the "
                       "continuous loop."),
                 _tab("embedded cost")),
        tables={"embedded cost": t})


# ----------------------------------------------------------------------------
# distance summary and findings: derived from the other sections
# ----------------------------------------------------------------------------
WHY = {
    "pid": ("the thesis does not say how its loops were implemented; the reading study picks "
            "the closest of the readings of eqs 4.6-4.10 (table 'pid readings'); about half "
            "of what remains is two pitch entries of Table 5.2 (trial and error, standard "
            "PSO), whose overshoots match but whose published rise times are half of ours: "
            "the same damping at twice the frequency, which no plant or unit reading gives "
            "while the roll, the same plant (Ixx = Iyy), reproduces Table 5.1; the rest is "
            "yaw and altitude rise times (ours 1.15-1.47 times slower)"),
    "backstepping": ("eqs 4.34-4.40 as printed, on eq 3.24's motors with no supply limit (the "
                     "thesis states none) and A5 = diag(1, 1, 1, 1) (the unit choice: the "
                     "thesis gives no A5), from 15 degrees undisturbed, reproduce every "
                     "settling and rise time of Tables 5.6-5.9 within 3 % (the closest of "
                     "the reading study, table 'backstepping readings'); the altitude's rise "
                     "is the entry that depends on the scenario readings: in eq 4.40 the last "
                     "step couples z5 to z4 through G^T, whose altitude entry (cos cos / m) "
                     "is 50 times smaller than the yaw's (1/Izz), so A5 and a 0 V floor that "
                     "clips the law's negative (braking) voltages in the first 0.36 s move it "
                     "(2.6 s with the floor and A5 = 10 I, against 3.98 s), the angles "
                     "hardly; what remains is 2.5 % on the altitude's settling (7.61 s "
                     "against 7.42 s)"),
    "smc": ("the closed loop is exactly the reaching law s' = -k1 sw(s) - k2 s, so for "
            "the sign law each entry is fixed by Table 5.15's gains, the initial error and "
            "the units: eqs 4.46-4.54 as printed (SI units) from 55 degrees, the run the "
            "section describes last before its tables, are within the tie of the closest "
            "reading (table 'smc readings'), clearly closer than any reading from 15 "
            "degrees; what remains is the roll's settling (1.6 s against 2.69 s), the yaw's "
            "rise (1.32 s against 1.0 s) and the altitude (metres, which no reading "
            "touches: 6.1 s and 3.96 s against 5.61 s and 3.37 s); neither the switching "
            "function, the sampling nor the disturbance pulses move any entry by more than "
            "0.01"),
}
"""Why each section's numbers differ from the thesis's (the distance summary's last column)."""


def _shown(v, metric, ch):
    """A metric as the distance table shows it: "≈ 0" below the tables' tolerance."""
    tol = _approx_rows(ch).get(ROW_NAME[metric] + (" (deg)" if channel(ch).is_angle else " (m)")
                               if metric == "SteadyStateError" else ROW_NAME[metric])
    if tol is not None and isinstance(v, (int, float)) and v != 0 and abs(v) < tol:
        return APPROX_ZERO
    return v


def _merged(sections, attr):
    out = {}
    for s in sections:
        out.update(getattr(s, attr))
    return out


def _distance_table(entries) -> Table:
    """Table ``"distance to the thesis"``: every :class:`~quadctl.thesis.records.ChannelEntry`."""
    rows = [[d.table, d.channel, d.column, ROW_NAME[d.metric], d.thesis,
             _shown(d.ours.cell(), d.metric, d.channel),
             _shown(d.tuned.cell(), d.metric, d.channel) if d.tuned is not None else "—",
             round(d.distance, 3)] for d in entries]
    return Table(["table", "channel", "column", "metric", "thesis", "thesis gains, quadctl",
                  "quadctl-tuned", "distance"], rows, title="Distance to the thesis",
                 caption="distance = |ours - thesis| / max(|ours|, |thesis|, floor) for the "
                         "thesis's gains on quadctl's model, floors 0.05 s and 1 %; a "
                         "steady-state error within 0.1° / 1 cm counts as the thesis's "
                         "≈ 0 (0: identical, 1: unstable, missing or opposite).")


def _distance_summary_table(summary) -> Table:
    """Table ``"distance summary"`` from :class:`~quadctl.thesis.records.TableDistance` records."""
    rows = []
    for d in summary:
        w = d.worst
        gap = (f"largest gap: {ROW_NAME[w.metric].lower()} of '{w.column}', thesis "
               f"{_fmt(w.thesis)} vs {_fmt(w.ours.cell())}. ")
        rows.append([f"Table {d.table}", _title(d.channel), round(d.mean, 3), round(d.max, 3),
                     gap + d.why])
    return Table(["table", "channel", "mean distance", "max distance", "why they differ"], rows,
                 title="Distance summary")


def section_distance(sections) -> Section:
    """How far every published number is from ours, from the sections' distance rows.

    Parameters
    ----------
    sections : sequence of Section
        The sections computed so far (those without distance rows add nothing).

    Returns
    -------
    Section
        Tables ``"distance to the thesis"`` (every number) and
        ``"distance summary"`` (per table: mean, max, largest gap and why).

    Examples
    --------
    >>> s = section_distance([])
    >>> len(s.tables["distance summary"].rows)
    0
    """
    drows = [d if isinstance(d, ChannelEntry) else ChannelEntry.from_mapping(d)
             for s in sections for d in s.distance_rows]
    found = _merged(sections, "findings")
    pid_reading = found.get("pid_reading") or REPRODUCTION["pid"].law_options()
    pid_text = ", ".join(f"{k}={v}" for k, v in pid_reading.items())
    bs_text = found.get("backstepping_reading", REPRODUCTION["backstepping"].label)
    smc_text = found.get("smc_reading", REPRODUCTION["smc"].label)
    per_table, worst = {}, {}
    for d in drows:
        dist = d.distance
        per_table.setdefault(d.table, []).append(dist)
        if dist > worst.get(d.table, (-1,))[0]:
            worst[d.table] = (dist, d)
    bound = found.get("pid_pitch_rise_bound") or {}
    pitch_rise = CHANNEL_TABLES["5.2"][2]
    bound_text = ("" if not bound else
                  "; the bound: with no damping at all (Kd = Ki = 0, Table 5.5's pitch Kp, the "
                  "reading used) the pitch rises in at best " + ", ".join(
                      f"{v:.3f} s ({k[0].lower() + k[1:]}, published "
                      f"{pitch_rise[k]['RiseTime']:g} s)"
                      for k, v in bound.items())
                  + ": any damping only slows it, so no reading of these gains reaches the "
                    "published rise times")
    summary = tuple(TableDistance(tab, CHANNEL_TABLES[tab][1], float(np.mean(ds)),
                                  float(np.max(ds)), worst[tab][1],
                                  WHY[CHANNEL_TABLES[tab][0]]
                                  + (bound_text if tab == "5.2" else ""))
                    for tab, ds in per_table.items())
    t = _distance_table(drows)
    s = _distance_summary_table(summary)
    reading = (f"PID: negative feedback e = r - y on all four loops (the thesis's y - r is "
               f"positive feedback for the angles and for z up), reading {pid_text}, "
               "ideal actuators. SMC: errors e = y_d - y on all four channels (the thesis's "
               "z - z_d for altitude is the same error once written z-up), derived from the "
               f"model, reading {smc_text}. Backstepping: derived from the model, reading "
               f"{bs_text}. Each reading is the closest of its law's reading study (the law as "
               f"printed when within {TIE:g} of the best).")
    content = (_text(reading), _tab("distance summary"),
               _text("Every published number: `tables/distance_to_the_thesis.csv`."),
               _tab("distance to the thesis"))
    return Section(key="distance", title="Distance to the thesis", content=content,
                   tables={"distance to the thesis": t, "distance summary": s},
                   findings={"mean_distance": {d.table: d.mean for d in summary}},
                   records=summary)


def _records(sections, kind):
    """Every record of one type over the sections, in their order."""
    return [r for s in sections for r in getattr(s, "records", ()) if isinstance(r, kind)]


def _entries(sections):
    """Every :class:`~quadctl.thesis.records.ChannelEntry` over the sections."""
    return [d for s in sections for d in getattr(s, "distance_rows", ())
            if isinstance(d, ChannelEntry)]


def section_findings(sections) -> FindingsSection:
    """The claims the reproduction establishes, each derived from the sections' records.

    Table ``"findings"`` lists them (id, claim, value); a claim whose records
    are missing (a section failed) is left out.  Only records are read
    (:mod:`quadctl.thesis.records`), never a rendered table.

    Parameters
    ----------
    sections : sequence of Section

    Returns
    -------
    FindingsSection
        Its records are :class:`~quadctl.thesis.records.Finding` s.

    Examples
    --------
    >>> section_findings([]).claims
    {}
    """
    found = []
    costs = [c for c in _records(sections, GainSetCost) if c.source == "thesis"]
    if costs:
        best = min(costs, key=lambda c: c.cost).label
        found.append(Finding("pid_lowest_cost", f"Of the thesis's three PID gain sets, {best!r} "
                             "has the lowest eq 5.1 cost on the 15° scenario.", best))
    entries = _entries(sections)
    for key, tabs in (("backstepping", ("5.6", "5.7", "5.8", "5.9")),
                      ("smc", ("5.11", "5.12", "5.13", "5.14"))):
        over = {e.table: e for e in entries if e.table in tabs and e.metric == "Overshoot"}
        if all(t in over for t in tabs):
            free = [CHANNEL_TABLES[t][1] for t in tabs
                    if over[t].ours.number is not None and over[t].ours.number < OVERSHOOT_FREE]
            found.append(Finding(
                f"{key}_overshoot_free",
                f"{key}: with the thesis's gains, the channels without overshoot "
                f"(< {OVERSHOOT_FREE:g} %) on the 15° scenario are "
                f"{', '.join(free) if free else 'none'} (the thesis reports none in "
                "every channel).", " ".join(free) or "none"))
    for o in _records(sections, RunOutcome):
        if o.actuators is not None and not o.variant and o.tilt == 55 and o.mass is None:
            found.append(Finding(f"55deg_{slug(o.label)}_{slug(o.actuators)}",
                                 f"55° ({o.actuators}): {o.label}: {o.outcome}.",
                                 o.outcome.kind.replace(" ", "-")))
    mass = _records(sections, MassRun)
    if mass:
        bad = [f"{r.label} {r.mass_label}" for r in mass if r.diverged]
        found.append(Finding("pid_mass_unstable", "PID gain sets unstable with a 600 or 550 g "
                             "plant: " + (", ".join(bad) if bad else "none") + ".",
                             "; ".join(bad) or "none"))
    claims = {f.id: f.value for f in found}
    return FindingsSection(key="findings", title="Findings by id",
                           content=(_text("The report's first section judges each claim of "
                                          "the thesis; the same findings by id, for scripts: "
                                          "`tables/findings.csv`."),),
                           tables={"findings": Table(["id", "claim", "value"],
                                                     [[f.id, f.claim, f.value] for f in found],
                                                     title="Findings")},
                           findings={"claims": claims}, claims=claims, records=tuple(found))
