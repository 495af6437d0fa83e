"""The report's findings: recovery outcomes of constructed responses, verdicts of
constructed claims, the claims read from constructed study tables, and the
summary as the report's first section."""

from __future__ import annotations

import numpy as np
import pytest

from quadctl.stepresponse import stepinfo
from quadctl.tables import Table
from quadctl.thesis.findings import (OUTCOMES, Claim, Outcome, recovery_outcome, summary_table,
                                     thesis_claims, verdict)
from quadctl.thesis.report import SUMMARY_TITLE, Study, render_summary, write_report
from quadctl.thesis.study import Block, Section, StudyConfig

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
        == "depends on actuators (fails: limited)"
    assert verdict([({"actuators": a}, a == "ideal") for a in ("ideal", "limited", "priority")]) \
        == "depends on actuators (holds: ideal)"
    # the dimension that decides is found even when it is not the first
    cases = [({"reading": r, "actuators": a}, a == "ideal")
             for r in ("used", "variant") for a in ("ideal", "limited")]
    assert verdict(cases) == "depends on actuators (holds: ideal)"
    # no single dimension decides: both named, the cases that hold listed
    xor = [({"reading": r, "actuators": a}, (r == "used") != (a == "ideal"))
           for r in ("used", "variant") for a in ("ideal", "limited")]
    assert verdict(xor) == "depends on reading and actuators (holds: used/limited; variant/ideal)"
    with pytest.raises(ValueError, match="no case"):
        verdict([])


COMPARISON = ["actuators", "scenario", "controller", "status", "φ settling (s)",
              "θ settling (s)", "ψ settling (s)", "z settling (s)", "cost (eq 5.1)",
              "saturated samples (%)"]


def _comparison(statuses):
    """A comparison table: (actuators, scenario, controller) -> status."""
    rows = [[a, s, c, st, 1.0, 1.0, 2.0, 3.0, 0.1, 0.0] for (a, s, c), st in statuses.items()]
    return Section(key="comparison", title="5.4",
                   tables={"comparison": Table(COMPARISON, rows)})


def _claim(claims, start):
    return next(c for c in claims if c.claim.startswith(start))


def test_pid_at_55_degrees_confirmed_refuted_depends_on():
    pid = "PID (APSO gains)"
    fails = {("ideal", "55°", pid): "unstable (t = 0.50 s)",
             ("limited", "55°", pid): "saturated and falling (t = 0.11 s)"}
    c = _claim(thesis_claims([_comparison(fails)]), "PID fails")
    assert c.verdict == "confirmed"
    assert c.number == "ideal: unstable (t = 0.50 s); limited: saturated and falling (t = 0.11 s)"
    ok = {k: "recovers" for k in fails}
    c = _claim(thesis_claims([_comparison(ok)]), "PID fails")
    assert c.verdict == "not confirmed" and c.number == "recovers with every actuator model (ideal; limited)"
    mixed = {**ok, ("limited", "55°", pid): "saturated and falling (t = 0.11 s)"}
    c = _claim(thesis_claims([_comparison(mixed)]), "PID fails")
    assert c.verdict == "depends on actuators (holds: limited)"
    assert c.number == "limited: saturated and falling (t = 0.11 s); recovers: ideal"


def test_laws_faster_than_the_pid_from_the_settling_columns():
    rows = {("ideal", "15°", "PID (APSO gains)"): "recovers",
            ("ideal", "15°", "Backstepping"): "recovers",
            ("ideal", "15°", "Sliding mode"): "recovers"}
    sec = _comparison(rows)
    t = sec.tables["comparison"]
    slow = {"PID (APSO gains)": 1.7, "Backstepping": 7.8, "Sliding mode": 1.2}
    table = Table(t.header, [[*r[:4], 1.0, 1.0, slow[r[2]], 1.0, *r[8:]] for r in t.rows])
    c = _claim(thesis_claims([Section(key="comparison", title="", tables={"comparison": table})]),
               "Backstepping and sliding mode settle faster")
    assert c.verdict == "depends on law (holds: Sliding mode)"
    assert c.number == "slowest channel PID 1.7 s, Backstepping 7.8 s, Sliding mode 1.2 s (15°, ideal)"


def test_pid_claims_from_the_cost_and_mass_tables():
    costs = Table(["gains", "cost (eq 5.1, 15 s)"],
                  [["thesis T&E", 0.129], ["thesis PSO", 0.128], ["thesis APSO", 0.0674],
                   ["quadctl PSO", 0.0338], ["quadctl APSO", 0.0358]])
    mass = Table(["gains", "mass", "cost", "z settling (s)", "z overshoot (%)",
                  "z steady-state error (m)", "roll settling (s)"],
                 [["thesis APSO", "650 g", 0.067, 1.54, 0.7, 0.005, 1.49],
                  ["thesis APSO", "550 g", "unstable", "unstable", "unstable", "unstable", 1.0]])
    # Table 5.1 (roll): T&E 0.129 deg and APSO 0.0326 deg against the thesis's "approx. 0"
    # (0.1 deg); Table 5.4 (altitude): all within 1 cm
    def metric_table(sse, unit):
        cols = [f"{g}: thesis gains, quadctl" for g in ("Trial and error", "Adaptive PSO")]
        return Table(["", *cols], [[f"Steady-state error ({unit})", *sse]])
    tables = {"pid costs": costs, "pid mass uncertainty": mass,
              "table 5.1": metric_table([0.129, 0.0326], "deg"),
              "table 5.4": metric_table([3.6e-5, 0.0057], "m")}
    claims = thesis_claims([Section(key="pid", title="", tables=tables)])
    sse = _claim(claims, "PID: no steady-state error")
    assert sse.verdict == "depends on gains (holds: Adaptive PSO)"
    assert sse.number == "largest 0.13 deg (Trial and error, φ); ≈ 0 is within 0.1 deg"
    best = _claim(claims, "PID: the APSO gains")
    assert best.verdict == "confirmed" and best.number == \
        "eq 5.1 cost 0.0674 (APSO) vs 0.128 (thesis PSO)"
    assert _claim(claims, "APSO tunes").verdict == "not confirmed"   # 0.0358 > 0.0338
    assert _claim(claims, "PID (APSO gains) stays stable").verdict == \
        "depends on mass (holds: 650 g)"


def test_missing_tables_leave_claims_out():
    assert thesis_claims([]) == ()
    assert [c.claim for c in thesis_claims([_comparison({})])] == []


# ---------------------------------------------------------------------------
# the summary is the report's first section
# ---------------------------------------------------------------------------
def _study(tmp_path, sections):
    return Study(StudyConfig.make(quick=True), tmp_path, tuple(sections))


def test_summary_is_the_first_section_and_fits_one_screen(tmp_path):
    pid = "PID (APSO gains)"
    sec = _comparison({("ideal", "55°", pid): "recovers",
                       ("limited", "55°", pid): "saturated and falling (t = 0.11 s)",
                       ("ideal", "55°", "Backstepping"): "recovers"})
    sec = Section(key=sec.key, title="5.4 Comparison", tables=sec.tables,
                  content=(Block("table", "comparison"),))
    write_report(_study(tmp_path, [sec]))
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    lines = md.splitlines()
    headings = [ln for ln in lines if ln.startswith("## ")]
    assert headings[0] == f"## {SUMMARY_TITLE}"
    end = lines.index(headings[1])
    assert end <= 25                              # one screen of Markdown
    summary = "\n".join(lines[:end])
    assert "**depends on actuators (holds: limited)**" in summary
    assert "**confirmed**" in summary             # backstepping recovers at 55°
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
