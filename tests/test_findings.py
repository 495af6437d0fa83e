"""The report's findings: recovery outcomes of constructed responses, verdicts of
constructed claims, the claims read from constructed study tables, and the
summary as the report's first section."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from quadctl.stepresponse import stepinfo
from quadctl.tables import Table
from quadctl.thesis.findings import (OUTCOMES, Claim, Outcome, recovery_outcome, summary_table,
                                     thesis_claims, verdict)
from quadctl.thesis.published import CHANNEL_TABLES
from quadctl.thesis.records import ChannelEntry, GainSetCost, MassRun, Measure, RunOutcome
from quadctl.thesis.report import SUMMARY_TITLE, Study, render_summary, write_report
from quadctl.thesis.study import (Block, ComparisonSection, LawSection, PIDSection, Section,
                                  StudyConfig, section_findings)

G = 9.81
T = np.linspace(0.0, 10.0, 10001)
CHANNELS = ("phi", "theta", "psi", "z")


class Run:
    """A constructed run: every channel's response and reference given as arrays."""

    def __init__(self, y, ref, saturated=None, diverged=False, t_diverged=None):
        self.t, self.channels = T, CHANNELS
        self._y, self._ref = y, ref
        self.saturated = np.zeros((len(T), 4), bool) if saturated is None else saturated
        self.diverged, self.t_diverged = diverged, t_diverged

    def __getitem__(self, name):
        return self._y[name]

    def reference(self, name):
        return np.full_like(T, self._ref[name])


def _run(z=None, psi=None, **kw):
    """15 deg -> 0 on the angles (time constant 0.3 s) and 3 m -> 4 m, unless replaced."""
    ang = np.deg2rad(15) * np.exp(-T / 0.3)
    y = {"phi": ang, "theta": ang, "psi": ang if psi is None else psi,
         "z": 4.0 - np.exp(-T / 0.3) if z is None else z}
    return Run(y, {"phi": 0.0, "theta": 0.0, "psi": 0.0, "z": 4.0}, **kw)


def _infos(run):
    # stepinfo on the arrays themselves: the outcome is judged against MATLAB's band
    return {c: stepinfo(run[c], T, yinit=float(run[c][0]) if c != "z" else 3.0,
                        yfinal=run._ref[c]) for c in CHANNELS}


def test_a_recovery_recovers_at_its_last_settling_time():
    r = _run()
    o = recovery_outcome(r, _infos(r))
    assert o.kind == "recovers" and o.recovered
    # first order: settles in tau ln 50 (the 2 % band)
    assert o.t == pytest.approx(0.3 * np.log(50), abs=2e-3)


def test_a_steady_offset_settles_outside_the_band():
    r = _run(z=3.9 - 0.9 * np.exp(-T / 0.5))           # comes to rest 10 cm low
    o = recovery_outcome(r, _infos(r))
    assert (o.kind, o.channel) == ("settles outside the band", "z")
    assert o.error == pytest.approx(-0.1, abs=1e-6)
    assert str(o) == "settles outside the band (z off by 0.1 m)"


def test_an_oscillation_is_stable_but_off():
    r = _run(psi=np.deg2rad(5) * np.cos(2 * np.pi * T))  # a 5 deg limit cycle in yaw
    o = recovery_outcome(r, _infos(r))
    assert (o.kind, o.channel) == ("stable but off", "psi")
    assert str(o).startswith("stable but off (ψ off by")


def test_a_saturated_fall_is_marked_when_it_starts():
    # climbs to 3.5 m at t = 1 s, then falls freely with the rotors saturated
    z = np.where(T < 1.0, 3.0 + 0.5 * T, 3.5 - 0.5 * G * (T - 1.0) ** 2)
    sat = np.zeros((len(T), 4), bool)
    sat[T >= 0.9, 0] = True
    r = _run(z=z, saturated=sat)
    o = recovery_outcome(r, _infos(r))
    assert (o.kind, o.channel) == ("saturated and falling", "z")
    # one 2 % band (2 cm) below the peak: 3.5 - g (t - 1)^2 / 2 = 3.48
    assert o.t == pytest.approx(1.0 + np.sqrt(2 * 0.02 / G), abs=2e-3)
    assert str(o) == f"saturated and falling (t = {o.t:.2f} s)"
    # the same fall without saturation is only "falling"
    r2 = _run(z=z)
    assert recovery_outcome(r2, _infos(r2)).kind == "falling"


def test_a_diverged_run_is_unstable_at_its_time():
    r = _run(diverged=True, t_diverged=2.32)
    o = recovery_outcome(r, _infos(r))
    assert (o.kind, o.t, str(o)) == ("unstable", 2.32, "unstable (t = 2.32 s)")


def test_outcome_validates_its_kind():
    assert OUTCOMES[0] == "recovers"
    with pytest.raises(ValueError, match="kind must be one of"):
        Outcome("no recovery")


# ---------------------------------------------------------------------------
# verdicts
# ---------------------------------------------------------------------------
def test_verdict_confirmed_refuted_and_depends_on():
    assert verdict([({"actuators": "ideal"}, True), ({"actuators": "limited"}, True)]) \
        == "confirmed"
    assert verdict([({"actuators": "ideal"}, False)]) == "not confirmed"
    assert verdict([({"actuators": "ideal"}, True), ({"actuators": "limited"}, False),
                    ({"actuators": "limited, priority"}, True)]) \
        == "depends on actuators (holds: ideal; limited, priority / fails: limited)"
    assert verdict([({"actuators": a}, a == "ideal") for a in ("ideal", "limited", "priority")]) \
        == "depends on actuators (holds: ideal / fails: limited; priority)"
    # the dimension that decides is found even when it is not the first
    cases = [({"reading": r, "actuators": a}, a == "ideal")
             for r in ("used", "variant") for a in ("ideal", "limited")]
    assert verdict(cases) == "depends on actuators (holds: ideal / fails: limited)"
    # no single dimension decides: both named, the cases that hold listed
    xor = [({"reading": r, "actuators": a}, (r == "used") != (a == "ideal"))
           for r in ("used", "variant") for a in ("ideal", "limited")]
    assert verdict(xor) == "depends on reading and actuators (holds: used/limited; variant/ideal / fails: used/ideal; variant/limited)"
    with pytest.raises(ValueError, match="no case"):
        verdict([])


# The comparison's controllers and scenarios as the records name them: law,
# initial tilt [deg], plant mass [kg] (None: nominal), disturbance pulses
LAW = {"PID (APSO gains)": "pid", "Backstepping": "backstepping", "Sliding mode": "smc"}
SCENARIO = {"15°": (15.0, None, False), "55°": (55.0, None, False),
            "55°, 550 g": (55.0, 0.55, False), "15°, disturbances": (15.0, None, True)}
UNSTABLE = Outcome("unstable", 0.5)
FALLING = Outcome("saturated and falling", 0.11, "z", -12.0)


def _outcome(act, scen, ctrl, outcome, settling=(1.0, 1.0, 2.0, 3.0)):
    tilt, mass, disturbed = SCENARIO[scen]
    diverged = outcome.kind == "unstable"
    cells = tuple(Measure(t_unstable=outcome.t) if diverged else Measure(v) for v in settling)
    return RunOutcome(ctrl, LAW[ctrl], "thesis", scen, tilt, mass, disturbed, outcome, cells,
                      tuple(Measure(0.0) for _ in settling), math.inf if diverged else 0.1,
                      diverged, 0.0, actuators=act)


def _comparison(statuses, settling=None):
    """A comparison section: (actuators, scenario, controller) -> Outcome."""
    runs = tuple(_outcome(a, s, c, o, *([settling[c]] if settling else []))
                 for (a, s, c), o in statuses.items())
    return ComparisonSection(key="comparison", title="5.4", records=runs)


def _claim(claims, start):
    return next(c for c in claims if c.claim.startswith(start))


def test_55_degrees_confirmed_refuted_depends_on():
    """The 55-degree runs of the nominal plant decide the central claim (one row: the PID
    fails where both nonlinear laws recover), per actuator model."""
    pid, bs, smc = "PID (APSO gains)", "Backstepping", "Sliding mode"
    ok = Outcome("recovers", 2.0)
    fails = {("ideal", "55°", pid): UNSTABLE, ("limited", "55°", pid): FALLING,
             **{(a, "55°", c): ok for a in ("ideal", "limited") for c in (bs, smc)}}
    c = _claim(thesis_claims([_comparison(fails)]), "Central claim")
    assert c.verdict == "confirmed"
    assert c.number == ("ideal: PID (APSO gains) unstable (t = 0.50 s); limited: PID (APSO "
                        "gains) saturated and falling (t = 0.11 s) (55° run)")
    every = {k: ok for k in fails}
    c = _claim(thesis_claims([_comparison(every)]), "Central claim")
    assert c.verdict == "not confirmed" and c.number == \
        "ideal: all recover; limited: all recover (55° run)"
    mixed = {**every, ("limited", "55°", pid): FALLING}
    c = _claim(thesis_claims([_comparison(mixed)]), "Central claim")
    assert c.verdict == "depends on actuators (holds: limited / fails: ideal)"
    # no separate 55-degree rows of the nominal plant: the central claim says it all
    assert not [k for k in thesis_claims([_comparison(mixed)])
                if k.claim.startswith(("PID fails", "Backstepping stabilizes"))]


def test_laws_faster_than_the_pid_from_the_settling_columns():
    rows = {("ideal", "15°", c): Outcome("recovers", 2.0) for c in LAW}
    slow = {"PID (APSO gains)": 1.7, "Backstepping": 7.8, "Sliding mode": 1.2}
    c = _claim(thesis_claims([_comparison(rows, {k: (1.0, 1.0, v, 1.0) for k, v in slow.items()})]),
               "Backstepping and sliding mode settle faster")
    assert c.verdict == "not confirmed (holds: Sliding mode / fails: Backstepping)"
    assert c.number == "slowest channel PID 1.7 s, Backstepping 7.8 s, Sliding mode 1.2 s (15°, ideal)"


def _pid_section(sse=((0.129, 0.0326), (3.6e-5, 0.0057)), full=False):
    """Table 5.5's three gain sets and quadctl's two: costs, the APSO gains' mass runs, and
    the steady-state errors of Tables 5.1 (roll, deg) and 5.4 (altitude, m) for trial and
    error and APSO (``full``: and every other entry of Tables 5.1-5.4, the standard PSO's
    steady-state errors 0.05 deg / 5 mm)."""
    costs = (GainSetCost("thesis T&E", "thesis", "trial_and_error", 0.129),
             GainSetCost("thesis PSO", "thesis", "pso", 0.128),
             GainSetCost("thesis APSO", "thesis", "apso", 0.0674),
             GainSetCost("quadctl PSO", "quadctl", "pso", 0.0338),
             GainSetCost("quadctl APSO", "quadctl", "apso", 0.0358))
    bad = Measure(t_unstable=2.0)
    mass = (MassRun("thesis APSO", "thesis", "apso", 0.65, 0.067, False, Measure(1.54),
                    Measure(0.7), Measure(0.005), Measure(1.49)),
            MassRun("thesis APSO", "thesis", "apso", 0.55, math.inf, True, bad, bad, bad, bad))
    given = {(tab, col): v for (tab, ch), vals in zip((("5.1", "phi"), ("5.4", "z")), sse)
             for col, v in zip(("Trial and error", "Adaptive PSO"), vals)}
    entries = []
    for tab, (sec, ch, cols) in CHANNEL_TABLES.items():
        if sec != "pid":
            continue
        for metric in ("SettlingTime", "RiseTime", "Overshoot", "SteadyStateError"):
            for col, pub in cols.items():
                if metric == "SteadyStateError" and (tab, col) in given:
                    v = given[(tab, col)]
                elif not full:
                    continue
                else:
                    v = 0.05 if metric == "SteadyStateError" else 0.9 * pub[metric]
                tuned = None if col == "Trial and error" else Measure(v)
                entries.append(ChannelEntry(tab, ch, col, metric, pub[metric], Measure(v), tuned))
    return PIDSection(key="pid", title="5.1", distance_rows=tuple(entries), records=costs + mass)


def test_pid_claims_from_the_cost_and_mass_records():
    # Table 5.1 (roll): T&E 0.129 deg and APSO 0.0326 deg against the thesis's "approx. 0"
    # (0.1 deg); Table 5.4 (altitude): all within 1 cm
    claims = thesis_claims([_pid_section()])
    sse = _claim(claims, "PID: no steady-state error")
    assert sse.verdict == "not confirmed (holds: Adaptive PSO / fails: Trial and error)"
    assert sse.number == "largest 0.13 deg (Trial and error, φ, 15° run); ≈ 0 is within 0.1 deg"
    best = _claim(claims, "PID: Table 5.5's APSO gains")
    assert best.verdict == "confirmed" and best.number == \
        "Table 5.5's gains, 15° run: eq 5.1 cost 0.0674 (APSO) vs 0.128 (thesis PSO)"
    # the next row's APSO cost is another run's, and says so
    assert "quadctl's own tunings" in _claim(claims, "APSO tunes").number
    assert _claim(claims, "APSO tunes").verdict == "not confirmed"   # 0.0358 > 0.0338
    assert _claim(claims, "PID (APSO gains) stays stable").verdict == \
        "depends on mass (holds: 650 g / fails: 550 g)"


def test_missing_records_leave_claims_out():
    assert thesis_claims([]) == ()
    assert [c.claim for c in thesis_claims([_comparison({})])] == []
    # a section of tables alone (a report's CSV read back) is no evidence
    t = Table(["gains", "cost (eq 5.1, 15 s)"], [["thesis APSO", 0.0674], ["thesis PSO", 0.128]])
    assert thesis_claims([Section(key="pid", title="", tables={"pid costs": t})]) == ()


# ---------------------------------------------------------------------------
# the claims are read from the records, never from a rendered table
# ---------------------------------------------------------------------------
def _law_sections():
    """Sections 5.2 and 5.3: every published entry of Tables 5.6-5.9 and 5.11-5.14 with
    made-up numbers of ours (backstepping overshoots by 2 % in every channel, the
    sliding mode by 0.5 % in yaw and not at all in the others)."""
    out = []
    for key in ("backstepping", "smc"):
        entries = []
        for tab, (sec, ch, cols) in CHANNEL_TABLES.items():
            if sec != key:
                continue
            for col, pub in cols.items():
                for metric, v in pub.items():
                    over = 2.0 if key == "backstepping" else (0.5 if ch == "psi" else 0.0)
                    ours = over if metric == "Overshoot" else \
                        (0.01 if metric == "SteadyStateError" else 1.1 * v)
                    entries.append(ChannelEntry(tab, ch, col, metric, v, Measure(ours),
                                                Measure(ours)))
        out.append(LawSection(key=key, title=key, distance_rows=tuple(entries)))
    return out


def _comparison_runs():
    """Every comparison run: the PID falls at 55° with limited rotors; backstepping is
    unstable at 55° with 550 g on ideal actuators; the rest recovers."""
    statuses = {}
    for act in ("ideal", "limited", "limited, priority"):
        for scen in SCENARIO:
            for ctrl in LAW:
                o = Outcome("recovers", 3.0)
                if (act, scen, ctrl) == ("limited", "55°", "PID (APSO gains)"):
                    o = FALLING
                elif (act, scen, ctrl) == ("ideal", "55°, 550 g", "Backstepping"):
                    o = UNSTABLE
                statuses[(act, scen, ctrl)] = o
    return _comparison(statuses)


def _with_views(sections):
    """The sections with the tables the study builds from their records."""
    from quadctl.thesis import study

    out = []
    for s in sections:
        tables = {}
        for e in s.distance_rows:
            key = f"table {e.table}"
            if key not in tables:
                tables[key] = (study._pid_channel_table(e.table, s.distance_rows)
                               if e.law == "pid" else
                               study._law_channel_table(e.table, s.distance_rows, "15 deg"))
        costs = s.records_of(GainSetCost)
        if costs:
            tables["pid costs"] = study._pid_costs_table(costs)
            tables["pid mass uncertainty"] = study._mass_table(s.records_of(MassRun), 15.0)
        runs = s.records_of(RunOutcome)
        if runs:
            tables["comparison"], tables["comparison variants"] = \
                study._comparison_tables(runs)
        out.append(replace(s, tables=tables))
    return out


def _restyled(table):
    """Another rendering of a table: other headings, row labels, title, caption, format."""
    rows = [[f"row {i}", *r[1:]] for i, r in enumerate(table.rows)]
    return Table([f"column {j}" for j in range(len(table.header))], rows,
                 title="another title", caption="another caption", fmt=".1e")


def _verdicts(sections):
    return ([(c.claim, c.verdict, c.number) for c in thesis_claims(sections)],
            section_findings(sections).records)


def test_claims_do_not_change_when_the_tables_are_renamed_or_reformatted(monkeypatch):
    """The claims and findings of a study read its records: renaming the tables' rows,
    headings and captions, formatting their numbers otherwise, or dropping the tables
    changes no claim, no verdict, no deciding number and no finding."""
    from quadctl.thesis import study

    sections = _with_views([_pid_section(full=True), *_law_sections(), _comparison_runs()])
    claims, found = _verdicts(sections)
    verdicts = {c: v for c, v, _ in claims}
    # the oracle: what the constructed numbers say
    assert verdicts["Backstepping handles 55° with a lighter airframe, 550 g (5.2, 5.4)"] == \
        "depends on actuators (holds: limited; limited, priority / fails: ideal)"
    assert verdicts["Backstepping and sliding mode: no overshoot (5.2, 5.3)"] == \
        "not confirmed (holds: Sliding mode / fails: Backstepping)"
    values = {f.id: f.value for f in found}
    assert (values["backstepping_overshoot_free"], values["smc_overshoot_free"]) == \
        ("none", "phi theta psi z")
    assert values["55deg_pid_apso_gains_limited"] == "saturated-and-falling"
    assert values["pid_lowest_cost"] == "thesis APSO"
    assert values["pid_mass_unstable"] == "thesis APSO 550 g"
    # the central claim first: it holds where the PID falls and both laws recover
    assert claims[0][0].startswith("Central claim") and claims[0][1] == \
        "depends on actuators (holds: limited / fails: ideal; limited, priority)"
    assert len(claims) == 10 and len(found) == 13
    # every table rendered otherwise, or none at all
    for tables in (lambda s: {k: _restyled(t) for k, t in s.tables.items()}, lambda s: {}):
        assert _verdicts([replace(s, tables=tables(s)) for s in sections]) == (claims, found)
    # the row labels renamed where the study names them
    monkeypatch.setattr(study, "ROW_NAME", {k: f"<{v}>" for k, v in study.ROW_NAME.items()})
    renamed = _with_views([replace(s, tables={}) for s in sections])
    assert renamed[1].tables["table 5.6"].rows[2][0] == "<Overshoot (%)>"
    assert _verdicts(renamed) == (claims, found)


# ---------------------------------------------------------------------------
# the summary is the report's first section
# ---------------------------------------------------------------------------
def _study(tmp_path, sections):
    return Study(StudyConfig.make(quick=True), tmp_path, tuple(sections))


def test_summary_is_the_first_section_and_fits_one_screen(tmp_path):
    pid = "PID (APSO gains)"
    sec = _comparison({("ideal", "55°", pid): Outcome("recovers", 2.0),
                       ("limited", "55°", pid): FALLING,
                       **{(a, s, c): Outcome("recovers", 3.0) for a in ("ideal", "limited")
                          for s in ("55°", "55°, 550 g") for c in ("Backstepping",
                                                                   "Sliding mode")}})
    sec = _with_views([replace(sec, title="5.4 Comparison",
                               content=(Block("table", "comparison"),))])[0]
    write_report(_study(tmp_path, [sec]))
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    lines = md.splitlines()
    headings = [ln for ln in lines if ln.startswith("## ")]
    assert headings[0] == f"## {SUMMARY_TITLE}"
    end = lines.index(headings[1])
    assert end <= 25                              # one screen of Markdown
    summary = "\n".join(lines[:end])
    assert "**depends on actuators (holds: limited / fails: ideal)**" in summary
    assert "**confirmed**" in summary             # backstepping recovers at 550 g
    assert "over 10 s" in summary and "15 s evaluation run" in summary
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert html.index("<h2>Findings: the thesis") < html.index("5.4 Comparison")


def test_summary_without_claims_says_so():
    assert "No claim could be checked" in render_summary([])


def test_summary_table_rejects_other_records():
    c = Claim("x", (({}, True),), "1")
    assert summary_table([c]).rows == (("x", "confirmed", "1"),)
    with pytest.raises(TypeError, match="Claim records"):
        summary_table([("x", True)])


def test_records_name_a_bad_field():
    with pytest.raises(ValueError, match="ChannelEntry.table must be one of"):
        ChannelEntry("5.99", "phi", "Sliding mode", "RiseTime", 1.0, Measure(1.0))
    with pytest.raises(TypeError, match="ChannelEntry.ours must be a Measure"):
        ChannelEntry("5.11", "phi", "Sliding mode", "RiseTime", 1.05, 1.1)
    with pytest.raises(TypeError, match="Measure.value must be a real number"):
        Measure("1.0")
    with pytest.raises(ValueError, match="MassRun.mass must be positive"):
        MassRun("thesis APSO", "thesis", "apso", 0.0, 1.0, False, *[Measure(1.0)] * 4)
    with pytest.raises(ValueError, match="RunOutcome.law must be one of"):
        replace(_outcome("ideal", "15°", "PID (APSO gains)", FALLING), law="lqr")
    with pytest.raises(TypeError, match="RunOutcome.outcome must be an Outcome"):
        replace(_outcome("ideal", "15°", "PID (APSO gains)", FALLING), outcome="recovers")
    assert ChannelEntry.from_mapping(dict(table="5.11", channel="phi", column="Sliding mode",
                                          metric="RiseTime", thesis=1.05, ours=1.05)).distance \
        == 0.0


def test_the_central_claim_comes_first_and_can_fail():
    """The issue's measurement: with ideal rotors all three recover from 55°, with limited
    rotors the PID and the sliding mode fall and backstepping goes unstable: the thesis's
    central claim holds under no actuator model."""
    pid, bs, smc = "PID (APSO gains)", "Backstepping", "Sliding mode"
    runs = {("ideal", "55°", c): Outcome("recovers", 2.0) for c in (pid, bs, smc)}
    runs.update({("limited", "55°", pid): FALLING, ("limited", "55°", smc): FALLING,
                 ("limited", "55°", bs): UNSTABLE})
    claims = thesis_claims([_comparison(runs)])
    c = claims[0]
    assert c.claim.startswith("Central claim")
    assert c.verdict == "not confirmed"
    assert c.number.startswith("ideal: all recover; limited: PID (APSO gains) saturated")
    # where the PID falls and both nonlinear laws recover, it holds
    runs.update({("limited", "55°", smc): Outcome("recovers", 3.0),
                 ("limited", "55°", bs): Outcome("recovers", 3.0)})
    assert thesis_claims([_comparison(runs)])[0].verdict == \
        "depends on actuators (holds: limited / fails: ideal)"


def test_the_disturbance_verdict_can_fail_and_names_the_assumed_size():
    """The pulse sizes are stated (10 % of the hover thrust), not fitted to the tables, so
    the rejection claim is a check that can fail: one disturbed run that does not recover
    makes it 'not confirmed', naming the run; either way the number says the size is
    quadctl's assumption."""
    from quadctl.thesis.scenarios import GUST_FRACTION

    runs = {(a, "15°, disturbances", c): Outcome("recovers", 2.0)
            for a in ("ideal", "limited") for c in ("Backstepping", "Sliding mode")}
    c = _claim(thesis_claims([_comparison(runs)]), "Backstepping and sliding mode reject")
    assert c.verdict == "confirmed" and "by construction" not in c.number
    assert f"{100 * GUST_FRACTION:g} % of the hover thrust" in c.number
    runs[("limited", "15°, disturbances", "Sliding mode")] = FALLING
    c = _claim(thesis_claims([_comparison(runs)]), "Backstepping and sliding mode reject")
    assert c.verdict != "confirmed" and "Sliding mode, limited" in c.number
