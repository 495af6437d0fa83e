"""What the study finds: the outcome of a recovery, and each claim of the thesis
with a verdict computed from the study's tables.

:func:`recovery_outcome` names what a run that does not recover does instead
(:data:`OUTCOMES`): it settles outside its band, it is stable but off, or it
is saturated and falling (the crash, with the time it starts to fall), or it
diverged.  :func:`thesis_claims` reads the claims of the thesis's chapter 5
against the sections' records (:mod:`quadctl.thesis.records`, never their
rendered tables) and :func:`verdict` gives each one "confirmed",
"not confirmed" or "depends on <what>" from its cases; :func:`summary_table`
is the report's first screen.

Examples
--------
>>> verdict([({"actuators": "ideal"}, True), ({"actuators": "limited"}, False)])
'depends on actuators (holds: ideal / fails: limited)'
>>> verdict([({"actuators": a}, a != "limited") for a in ("ideal", "limited", "priority")])
'depends on actuators (holds: ideal; priority / fails: limited)'
>>> verdict([({"gains": g}, g == "APSO") for g in ("T&E", "APSO")], universal=True)
'not confirmed (holds: APSO / fails: T&E)'
>>> verdict([({"actuators": "ideal"}, True)])
'confirmed'
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..channels import channel, state_names
from ..stepresponse import stepinfo
from ..tables import Table
from .readings import SSE_TOL
from .records import ChannelEntry, GainSetCost, MassRun, RunOutcome
from .scenarios import GUST_FRACTION

__all__ = ["Outcome", "OUTCOMES", "recovery_outcome", "Claim", "verdict", "thesis_claims",
           "summary_table", "CONFIRMED", "NOT_CONFIRMED", "OVERSHOOT_ZERO"]

OVERSHOOT_ZERO = 1e-3
"""Overshoot [%] below which the report shows "≈ 0" (numerically none)."""

CONFIRMED = "confirmed"
NOT_CONFIRMED = "not confirmed"

OUTCOMES = ("recovers", "settles outside the band", "stable but off", "saturated and falling",
            "falling", "unstable")
"""The kinds of :class:`Outcome`, from best to worst:

- ``"recovers"``: every channel settles in its band (2 % of its change);
- ``"settles outside the band"``: not diverged, and every channel that is
  outside its band at the end has come to rest there (over the last part of
  the run it moves less than its band): a steady offset;
- ``"stable but off"``: not diverged, but a channel is outside its band and
  still moving at the end (slow, drifting or oscillating);
- ``"saturated and falling"``: the altitude is below its band and still
  descending at the end, with rotors saturated: the airframe is crashing
  (``"falling"`` if no rotor saturated);
- ``"unstable"``: the run diverged (the simulation's finiteness rule).
"""

_FALLING = ("saturated and falling", "falling")


@dataclass(frozen=True)
class Outcome:
    """How a run ends: one of :data:`OUTCOMES`, when, and which channel decides it.

    Attributes
    ----------
    kind : str
        One of :data:`OUTCOMES`.
    t : float or None
        The time it refers to [s]: the last channel's settling time
        (``"recovers"``), when the fall starts (the altitude one band below
        its last peak, ``"saturated and falling"``), the divergence
        (``"unstable"``); None otherwise.
    channel : str or None
        The state name of the channel that decides it (``"z"`` for a fall).
    error : float
        That channel's error at the end of the run, in display units (deg,
        m); NaN when it does not apply.

    Examples
    --------
    >>> str(Outcome("saturated and falling", 1.234, "z", -12.0))
    'saturated and falling (t = 1.23 s)'
    >>> str(Outcome("settles outside the band", None, "psi", 0.5))
    'settles outside the band (ψ off by 0.5 deg)'
    """

    kind: str
    t: float | None = None
    channel: str | None = None
    error: float = float("nan")

    def __post_init__(self):
        if self.kind not in OUTCOMES:
            raise ValueError(f"kind must be one of {OUTCOMES}, got {self.kind!r}")

    def __str__(self):
        if self.kind in ("unstable", *_FALLING) and self.t is not None:
            return f"{self.kind} (t = {self.t:.2f} s)"
        if self.kind in ("settles outside the band", "stable but off") and self.channel:
            ch = channel(self.channel)
            sym = ch.title.rsplit(" ", 1)[-1]
            return f"{self.kind} ({sym} off by {abs(self.error):.2g} {ch.display_unit})"
        return self.kind

    @property
    def recovered(self) -> bool:
        """Whether the kind is ``"recovers"``."""
        return self.kind == "recovers"


def _window(t, fraction=0.1, least=1.0):
    """Index where the run's last part starts: its last ``fraction``, at least ``least`` s."""
    span = max(fraction * (t[-1] - t[0]), min(least, t[-1] - t[0]))
    return int(np.searchsorted(t, t[-1] - span))


def recovery_outcome(result, infos=None) -> Outcome:
    """The :class:`Outcome` of a run: recovers, or what it does instead.

    Parameters
    ----------
    result : SimulationResult
        Or any object with ``t``, ``diverged``, ``t_diverged``,
        ``result[state]``, ``reference(state)``, ``channels`` and optionally
        ``saturated`` (samples x rotors, bool).
    infos : Mapping, optional
        Channel -> :class:`~quadctl.StepInfo` of the run (default:
        :func:`quadctl.stepinfo` of it, 2 % band).

    Returns
    -------
    Outcome
        Decided in this order: diverged (``"unstable"``); every channel
        settled (``"recovers"``); the altitude below its band and descending
        over the last part of the run (the last 10 %, at least 1 s):
        ``"saturated and falling"`` with ``t`` the time the altitude is one
        band below its last peak (the peak after its last time in the band,
        if it was ever there), if a rotor saturates from then on, else
        ``"falling"``; every unsettled channel at rest there (its range
        over the last part within its band): ``"settles outside the band"``;
        else ``"stable but off"``.

    Examples
    --------
    >>> import quadctl as qc
    >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=4.0))
    >>> recovery_outcome(r).kind
    'recovers'
    """
    if result.diverged:
        return Outcome("unstable", getattr(result, "t_diverged", None))
    infos = stepinfo(result) if infos is None else infos
    chans = [c for c in getattr(result, "channels", state_names()) if c in infos]
    unsettled = [c for c in chans if not math.isfinite(infos[c].SettlingTime)]
    if not unsettled:
        return Outcome("recovers", max(infos[c].SettlingTime for c in chans))
    t = np.asarray(result.t, dtype=float)
    k0 = _window(t)

    def band(c):
        i = infos[c]
        return i.settling_threshold * abs(i.yfinal - i.yinit)

    def error(c):
        return np.asarray(result[c], dtype=float) - np.asarray(result.reference(c), dtype=float)

    if "z" in unsettled:
        e, b = error("z"), band("z")
        z = np.asarray(result["z"], dtype=float)
        if e[-1] < -b and z[-1] < z[k0] - b:
            inside = np.flatnonzero(e >= -b)
            k_in = int(inside[-1]) if inside.size else 0
            k_peak = k_in + int(np.argmax(z[k_in:]))
            below = np.flatnonzero(z[k_peak:] < z[k_peak] - b)
            k_fall = k_peak + (int(below[0]) if below.size else 0)
            sat = np.asarray(getattr(result, "saturated", np.zeros((len(t), 1))), dtype=bool)
            saturated = sat.ndim == 2 and sat.shape[0] == len(t) and bool(sat[k_fall:].any())
            return Outcome("saturated and falling" if saturated else "falling",
                           float(t[k_fall]), "z", float(e[-1]))
    moving = []
    for c in unsettled:
        y = np.asarray(result[c], dtype=float)[k0:]
        if float(np.ptp(y)) > band(c):
            moving.append(c)
    worst = max(moving or unsettled, key=lambda c: abs(error(c)[-1]) / max(band(c), 1e-12))
    return Outcome("stable but off" if moving else "settles outside the band", None, worst,
                   float(error(worst)[-1] * channel(worst).scale))


# ----------------------------------------------------------------------------
# claims and verdicts
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Claim:
    """One claim of the thesis and what the study measured for it.

    Attributes
    ----------
    claim : str
        The claim in words, with where the thesis makes it.
    cases : tuple of (Mapping, bool)
        Each case the claim was checked on: its conditions (dimension ->
        value, e.g. ``{"actuators": "limited"}``) and whether the claim
        holds there.
    number : str
        The one number that decides the verdict, in words, naming its run.
    universal : bool
        The cases are the claim's own "every" ("with any of the three gain
        sets", "backstepping and sliding mode"): one that fails makes the
        claim not confirmed (:func:`verdict`), instead of "depends on".

    Examples
    --------
    >>> c = Claim("PID fails at 55° (5.4)", (({"actuators": "ideal"}, False),), "recovers in 1.5 s")
    >>> c.verdict
    'not confirmed'
    """

    claim: str
    cases: tuple
    number: str
    universal: bool = False

    @property
    def verdict(self) -> str:
        """:func:`verdict` of the cases."""
        return verdict(self.cases, universal=self.universal)


def verdict(cases, *, universal: bool = False) -> str:
    """"confirmed" (the claim holds in every case), "not confirmed" (in none), or
    "depends on <dimension> (holds: <values> / fails: <values>)".

    One wording for one situation: a mixed verdict always names both the
    values where the claim holds and those where it fails.

    Parameters
    ----------
    cases : sequence of (Mapping, bool)
        Each case's conditions (dimension -> value) and whether the claim holds.
    universal : bool
        The cases are what the claim quantifies over (see :class:`Claim`):
        mixed cases give "not confirmed (holds: ... / fails: ...)".

    Returns
    -------
    str
        For mixed cases, the dimension whose value alone decides (the first
        such in the cases' order), with the values where the claim holds
        and where it fails, each list separated by "; "; if no single
        dimension decides, every dimension is named and the cases listed
        as ``value/value``.

    Raises
    ------
    ValueError
        If there are no cases.

    Examples
    --------
    >>> verdict([({"law": "SMC", "actuators": "ideal"}, True),
    ...          ({"law": "SMC", "actuators": "limited"}, False),
    ...          ({"law": "backstepping", "actuators": "ideal"}, True),
    ...          ({"law": "backstepping", "actuators": "limited"}, False)])
    'depends on actuators (holds: ideal / fails: limited)'
    >>> verdict([({"law": "SMC"}, False), ({"law": "backstepping"}, False)])
    'not confirmed'
    """
    cases = [(dict(c), bool(h)) for c, h in cases]
    if not cases:
        raise ValueError("cases: no case to decide on")
    holds = [h for _, h in cases]
    if all(holds):
        return CONFIRMED
    if not any(holds):
        return NOT_CONFIRMED
    dims = []
    for c, _ in cases:
        dims += [d for d in c if d not in dims]
    head = None
    for d in dims:
        by_value = {}
        for c, h in cases:
            by_value.setdefault(c.get(d), set()).add(h)
        if all(len(v) == 1 for v in by_value.values()):
            yes = [str(v) for v, s in by_value.items() if True in s]
            no = [str(v) for v, s in by_value.items() if True not in s]
            head = f"depends on {d}"
            break
    if head is None:
        yes = list(dict.fromkeys("/".join(str(v) for v in c.values()) for c, h in cases if h))
        no = list(dict.fromkeys("/".join(str(v) for v in c.values())
                                for c, h in cases if not h))
        head = f"depends on {' and '.join(dims)}"
    if universal:
        head = NOT_CONFIRMED
    return f"{head} (holds: {'; '.join(yes)} / fails: {'; '.join(no)})"


def _records(sections, kind):
    """Every record of one type over the sections, in their order."""
    return [r for s in sections for r in getattr(s, "records", ()) if isinstance(r, kind)]


def _entries(sections, law=None, metric=None):
    """The sections' :class:`~quadctl.thesis.records.ChannelEntry` s (of one law, one metric)."""
    return [d for s in sections for d in getattr(s, "distance_rows", ())
            if isinstance(d, ChannelEntry) and (law is None or d.law == law)
            and (metric is None or d.metric == metric)]


def _pid_claims(sections):
    out = []
    costs = _records(sections, GainSetCost)
    thesis = {c.label: c.cost for c in costs if c.source == "thesis" and not math.isnan(c.cost)}
    if thesis:
        best = min(thesis, key=thesis.get)
        apso = next((c.label for c in costs if c.source == "thesis" and c.method == "apso"
                     and c.label in thesis), None)
        if apso is not None:
            other = min((k for k in thesis if k != apso), key=thesis.get, default=None)
            out.append(Claim(
                "PID: Table 5.5's APSO gains give the best response of its three gain sets "
                "(5.1)",
                (({}, best == apso),),
                f"Table 5.5's gains, 15° run: eq 5.1 cost {thesis[apso]:.3g} (APSO) vs "
                f"{thesis[other]:.3g} ({other})"
                if other else f"Table 5.5's gains, 15° run: eq 5.1 cost {thesis[apso]:.3g}"))
    ours = {c.method: c for c in costs if c.source == "quadctl" and not math.isnan(c.cost)}
    if "pso" in ours and "apso" in ours:
        pso, apso = ours["pso"].cost, ours["apso"].cost
        out.append(Claim("APSO tunes the PID better than the standard PSO (4.2, 5.1)",
                         (({}, apso < pso),),
                         f"quadctl's own tunings, 15° run: eq 5.1 cost {apso:.3g} (APSO) vs "
                         f"{pso:.3g} (PSO)"))
    sse = []
    for e in _entries(sections, "pid", "SteadyStateError"):
        v = e.ours.number
        if v is not None:
            tol = SSE_TOL["angle" if channel(e.channel).is_angle else "z"]
            sse.append((e.column, abs(v) / tol, e.channel, abs(v)))
    if sse:
        w = max(sse, key=lambda s: s[1])
        sym = channel(w[2]).title.rsplit(" ", 1)[-1]
        unit = channel(w[2]).display_unit
        tol = SSE_TOL["angle" if channel(w[2]).is_angle else "z"]
        gains = list(dict.fromkeys(s[0] for s in sse))  # a gain set holds on every channel
        cases = tuple(({"gains": g}, all(s[1] <= 1 for s in sse if s[0] == g)) for g in gains)
        out.append(Claim("PID: no steady-state error with any of the three gain sets (5.1)",
                         cases, f"largest {w[3]:.2g} {unit} ({w[0]}, {sym}, 15° run); "
                         f"≈ 0 is within {tol:g} {unit}", universal=True))
    mass = [r for r in _records(sections, MassRun) if r.source == "thesis" and r.method == "apso"]
    if mass:
        cases = tuple(({"mass": r.mass_label}, not r.diverged) for r in mass)
        light = mass[-1]
        num = light.z_settling.number
        out.append(Claim("PID (APSO gains) stays stable with a lighter airframe, 650-550 g (5.1)",
                         cases, f"z settles in {num:.3g} s at {light.mass_label}"
                         if num is not None
                         else f"z: {light.z_settling.cell()} at {light.mass_label}"))
    return out


def _comparison_cases(sections, law, *, tilt, mass=None, disturbed=False):
    """The comparison's runs of one law (the reading used) on one scenario, in actuator order."""
    return [o for o in _records(sections, RunOutcome)
            if o.actuators is not None and not o.variant and o.law == law and o.tilt == tilt
            and o.mass == mass and o.disturbed == disturbed]


def _first_failing(runs):
    for o in runs:
        if not o.recovered:
            return f"{o.actuators}: {o.outcome}"
    return None


_CENTRAL = ("pid", "backstepping", "smc")


def _central_claim(sections):
    """The thesis's central claim, first on the report: the nonlinear laws handle 55°
    where the PID fails, per actuator model (the three laws' 55° runs)."""
    runs = {law: {o.actuators: o for o in _comparison_cases(sections, law, tilt=55)}
            for law in _CENTRAL}
    acts = [a for a in runs["pid"] if all(a in runs[law] for law in _CENTRAL)]
    if not acts:
        return []
    cases = tuple(({"actuators": a}, not runs["pid"][a].recovered
                   and runs["backstepping"][a].recovered and runs["smc"][a].recovered)
                  for a in acts)
    def said(a):
        bad = [f"{runs[law][a].label} {runs[law][a].outcome}" for law in _CENTRAL
               if not runs[law][a].recovered]
        return f"{a}: " + (", ".join(bad) if bad else "all recover")

    return [Claim("Central claim: backstepping and sliding mode handle 55° where the PID "
                  "fails (5.4, 6)", cases, "; ".join(said(a) for a in acts) + " (55° run)")]


def _law_claims(sections, overshoot_free):
    out = []
    # at 55 degrees on the nominal plant the central claim (first) says what each law does;
    # with a lighter airframe, each law on its own
    for law, sec in (("backstepping", "5.2"), ("smc", "5.3")):
        runs = _comparison_cases(sections, law, tilt=55, mass=0.55)
        if runs:
            worst = _first_failing(runs)
            out.append(Claim(f"{runs[0].label} handles 55° with a lighter airframe, 550 g "
                             f"({sec}, 5.4)",
                             tuple(({"actuators": o.actuators}, o.recovered) for o in runs),
                             worst or "recovers with every actuator model"))
    dist = [o for law in ("backstepping", "smc")
            for o in _comparison_cases(sections, law, tilt=15, disturbed=True)]
    if dist:
        bad = next((f"{o.label}, {o.actuators}: {o.outcome}" for o in dist if not o.recovered),
                   None)
        out.append(Claim("Backstepping and sliding mode reject the disturbances (5.2, 5.3)",
                         tuple(({"law": o.label, "actuators": o.actuators}, o.recovered)
                               for o in dist),
                         (bad or "both recover with every actuator model")
                         + f" (15° run; the thesis gives no pulse size: quadctl's, "
                           f"assumed, are {100 * GUST_FRACTION:g} % of the hover thrust)"))
    settle, names = {}, {}
    for law in ("pid", "backstepping", "smc"):
        for o in _comparison_cases(sections, law, tilt=15):
            if o.actuators == "ideal":
                vals = [m.number for m in o.settling]
                settle[law] = max(vals) if all(v is not None for v in vals) else None
                names[law] = o.label
    if settle.get("pid") is not None and len(settle) == 3:
        p = settle["pid"]
        cases = tuple(({"law": names[law]}, settle[law] is not None and settle[law] < p)
                      for law in ("backstepping", "smc"))
        out.append(Claim("Backstepping and sliding mode settle faster than the optimal PID "
                         "(5.2, 5.3)", cases, universal=True, number=
                         "slowest channel " + ", ".join(
                             f"{'PID' if law == 'pid' else names[law]} {v:.3g} s"
                             for law, v in settle.items() if v is not None)
                         + " (15°, ideal)"))
    over = []
    for law in ("backstepping", "smc"):
        for e in _entries(sections, law, "Overshoot"):
            if e.ours.number is not None:
                over.append((e.column, e.channel, e.ours.number))
    if over:
        w = max(over, key=lambda o: o[2])
        sym = channel(w[1]).title.rsplit(" ", 1)[-1]
        present = list(dict.fromkeys(o[0] for o in over))
        names = " and ".join([present[0]] + [p.lower() for p in present[1:]])
        secs = ", ".join({"Backstepping": "5.2", "Sliding mode": "5.3"}[p] for p in present)
        out.append(Claim(f"{names}: no overshoot ({secs})",
                         tuple(({"law": p}, all(v < overshoot_free for law, _, v in over
                                                 if law == p)) for p in present),
                         universal=True, number=
                         ("largest ≈ 0 %" if w[2] < OVERSHOOT_ZERO else
                          f"largest {w[2]:.2g} % ({w[0]}, {sym})") + "; 'none' is below "
                         f"{overshoot_free:g} % (the runs of Tables 5.6-5.9, 5.11-5.14)"))
    return out


def thesis_claims(sections, *, overshoot_free: float = 1.0) -> tuple:
    """The claims of the thesis's chapter 5, each with its cases from the sections' records.

    Only the sections' records are read (their ``distance_rows`` and
    ``records``, :mod:`quadctl.thesis.records`), never a rendered table, so
    a renamed row, caption or number format changes no claim.  A claim
    whose records are missing (a section failed or did not run) is left out.

    Parameters
    ----------
    sections : sequence of Section
        As returned by the study (:mod:`quadctl.thesis.study`).
    overshoot_free : float
        Overshoot [%] below which a response counts as having none.

    Returns
    -------
    tuple of Claim

    Examples
    --------
    >>> thesis_claims([])
    ()
    """
    sections = tuple(sections)
    return tuple(_central_claim(sections) + _pid_claims(sections)
                 + _law_claims(sections, overshoot_free))


def summary_table(claims: Sequence[Claim]) -> Table:
    """The report's first screen: each claim, its verdict and the number that decides it.

    Parameters
    ----------
    claims : sequence of Claim

    Returns
    -------
    Table
        Columns ``"the thesis claims"``, ``"verdict"``, ``"deciding number"``.

    Examples
    --------
    >>> c = Claim("SMC has no overshoot (5.3)", (({}, True),), "largest 0.002 %")
    >>> print(summary_table([c]).to_markdown())
    | the thesis claims | verdict | deciding number |
    | --- | --- | --- |
    | SMC has no overshoot (5.3) | confirmed | largest 0.002 % |
    """
    for c in claims:
        if not isinstance(c, Claim):
            raise TypeError(f"claims must be Claim records, got {type(c).__name__}")
    return Table(["the thesis claims", "verdict", "deciding number"],
                 [[c.claim, c.verdict, c.number] for c in claims])

