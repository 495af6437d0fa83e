"""The scenario readings of the reading study, each against a hand-worked case.

quadctl.thesis.readings crosses the law readings with readings of the
scenario that chapter 5 leaves open: which run a table set follows (``run``,
15 or 55 degrees), whether the section's disturbances act on it
(``disturbances``), and for the voltage-driven backstepping the motors'
supply (``supply``: eq 3.24 unbounded, or floored at 0 V) and the
unpublished ``A5`` (``a5``).  Oracles, none of them the code's own output:

* the sliding mode's closed loop is exactly the reaching law
  ``s' = -k1 sign(s) - k2 s`` with ``s = c e + e'`` (eq 4.46), solved by hand
  for the 55-degree start: reaching time ``ln(1 + k2 |s0| / k1) / k2``, then
  ``e = e(t_r) exp(-c (t - t_r))`` on the surface;
* the backstepping's error dynamics (eqs 4.34-4.40) on an unbounded supply
  with ``A5 = I``: per angle channel ``z1' = -a1 z1 + z2``,
  ``z2' = -z1 - a2 z2 + g z5``, ``z5' = -g z2 - a5 z5`` with ``g`` the entry
  of eq 4.40's ``G`` (``l/Ixx``, ``l/Iyy``, ``1/Izz``),
  simulated by python-control's ``initial_response``;
* eq 3.24 itself, ``Omega' = -r0 - r1 Omega - r2 Omega^2 + r3 v``: the voltage
  the motors received, recovered from the rotor speeds;
* causality and the decoupling of the laws: an undisturbed run equals the
  disturbed one up to the pulses' onset, and where the pulse does not reach;
* the disturbance placement (``onsets``, ``z_sign``, ``roll_sign``, ``shape``):
  the onsets as sections 5.2 and 5.3 state them, written out here from the
  thesis's text; the sizes from Table 3.1 (10 % of the hover thrust); the
  sliding-mode altitude during its reaching phase, where the law makes the
  error dynamics exactly linear (``s' = -k1 - k2 s - d/m``, ``e' = -c e + s``),
  so a pulse's effect on the altitude is its convolution with the impulse
  response ``(exp(-k2 t) - exp(-c t)) / (c - k2)``, by hand; and the mirror
  invariance of a linear closed loop (the flipped force or torque gives the
  opposite deviation);
* the published Tables 5.6-5.9 and 5.11-5.14.
"""

from __future__ import annotations

import math

import numpy as np
import pytest


from quadctl.simulation import simulate
from quadctl.stepresponse import stepinfo
from quadctl.thesis import readings as rd
from quadctl.thesis.published import CHANNEL_TABLES, GAIN_TABLES
from quadctl.thesis.scenarios import PULSE, ROLL_TORQUE, THESIS_PARAMS, Z_FORCE

DEG = math.pi / 180
_trapezoid = getattr(np, "trapezoid", None) or np.trapz   # numpy >= 2.0, else its older name
ANGLES = {"phi": ("roll", "Ixx"), "theta": ("pitch", "Iyy"), "psi": ("yaw", "Izz")}


def _run(reading):
    return simulate(reading.model(), reading.controller(), reading.scenario())


@pytest.fixture(scope="module")
def bs_runs():
    """The backstepping as reproduced (no supply limit, A5 = I) from 15 and 55 degrees,
    undisturbed and disturbed, and on the 0 V floor from 55 degrees."""
    r = rd.REPRODUCTION["backstepping"]
    cases = {"15": r.replace(run=15, disturbances="none"),
             "15 pulses": r.replace(run=15, disturbances="pulses"),
             "55": r.replace(run=55, disturbances="none"),
             "55 floor": r.replace(run=55, disturbances="none", supply="0 V floor")}
    return {k: (v, _run(v)) for k, v in cases.items()}


# -----------------------------------------------------------------------------
# the dimensions themselves
# -----------------------------------------------------------------------------
def test_the_scenario_dimensions_reach_the_model_the_law_and_the_scenario():
    bs = rd.REPRODUCTION["backstepping"]
    assert bs.as_dict == {"level": "voltage", "z5": "wrench", "supply": "unbounded",
                          "a5": "unit", "run": 15, "disturbances": "none"}
    assert bs.model().ideal_actuators and bs.model().actuation == "voltage"
    assert not bs.replace(supply="0 V floor").model().ideal_actuators
    g = bs.controller().gains
    assert (g.a5_1, g.a5_2, g.a5_3, g.a5_4) == (1.0, 1.0, 1.0, 1.0)
    assert bs.replace(a5="preset").controller().gains.a5_1 == 10.0
    # Table 5.10's A1..A4 whatever A5
    t510 = GAIN_TABLES["5.10"]
    assert (g.a1_phi, g.a2_phi, g.a3_psi, g.a4_z) == (t510["A1"][0], t510["A2"][0],
                                                       t510["A3"][0], t510["A4"][1])
    assert bs.law_options() == {"level": "voltage", "z5": "wrench"}
    for law, onsets in (("backstepping", {"fz": 7.0}), ("smc", {"fz": 5.0, "tx": 7.0})):
        r = rd.AS_PRINTED[law]
        for run in rd.RUNS:
            x0 = r.replace(run=run).scenario().initial_state()
            assert np.rad2deg(x0[[0, 2, 4]]) == pytest.approx([run] * 3)
        on = {d.channel: d.start for d in r.replace(disturbances="pulses").scenario().disturbances
              if d.magnitude != 0}
        assert on == onsets
        assert all(d.magnitude == 0 for d in r.replace(disturbances="none").scenario().disturbances)
    # the wrench-level backstepping has no supply nor A5; the PID keeps its one run
    assert all("supply" not in r.as_dict for r in rd.readings("backstepping")
               if r.as_dict["level"] == "wrench")
    assert all(not set(r.as_dict) & set(rd.SCENARIO_OPTIONS) for r in rd.readings("pid"))
    assert rd.AS_PRINTED["pid"].scenario().name == "15 deg"


def test_the_ranking_table_shows_the_scenario_readings():
    a, b = rd.AS_PRINTED["backstepping"], rd.REPRODUCTION["backstepping"]
    t = rd.ranking_table("backstepping", [rd.ReadingScore(b, 0, 0, 0, 0.005),
                                          rd.ReadingScore(a, 0, 0, 0, 0.04)])
    assert tuple(t.columns[1:3]) == ("reading", "scenario")
    assert list(t.cells[0][1:3]) == ["level=voltage, z5=wrench",
                               "supply=unbounded, a5=unit, run=15, disturbances=none"]
    assert t.cells[0][-1] == "used" and t.cells[1][-1] == "as printed"


# -----------------------------------------------------------------------------
# run = 55, sliding mode: the reaching law in closed form
# -----------------------------------------------------------------------------
def _reaching_law_error(t, e0, c, k1, k2):
    """e(t) of s = c e + e' under s' = -k1 sign(s) - k2 s from e(0) = e0, e'(0) = 0."""
    s0 = c * e0
    sg = math.copysign(1.0, s0)
    tr = math.log(1 + k2 * abs(s0) / k1) / k2
    a, b = s0 + sg * k1 / k2, -sg * k1 / k2          # s(t) = a exp(-k2 t) + b until t_r

    def reach(t):                                     # e' = -c e + s(t)
        return (e0 * np.exp(-c * t) + a * (np.exp(-k2 * t) - np.exp(-c * t)) / (c - k2)
                + b * (1 - np.exp(-c * t)) / c)

    e_r = reach(tr)
    return np.where(t < tr, reach(t), e_r * np.exp(-c * (t - tr))), tr


def test_the_sliding_mode_from_55_degrees_is_the_reaching_law_in_closed_form():
    """Eqs 4.46-4.54 as printed (sign, SI units) from 55 degrees: each angle's error
    is the hand-worked solution of the reaching law with Table 5.15's gains (to the
    chattering of the sign law), and so are its settling and rise times."""
    reading = rd.AS_PRINTED["smc"]
    assert reading.run == 55 and not reading.disturbed
    r = _run(reading)
    info = stepinfo(r)
    for ch, (name, _inertia) in ANGLES.items():
        c, k1, k2 = GAIN_TABLES["5.15"][name]
        e_cf, tr = _reaching_law_error(r.t, -55 * DEG, c, k1, k2)
        y = np.asarray(r[ch])
        assert np.max(np.abs(-y - e_cf)) < 2e-3, ch           # rad, against 0.96
        s = c * (-y) + (-np.asarray(r["d" + ch]))
        reached = r.t[np.argmax(np.abs(s) < 1e-2)]
        assert reached == pytest.approx(tr, abs=0.02), ch
        hand = stepinfo(-e_cf, r.t, yfinal=0.0, yinit=55 * DEG)
        assert info[ch].SettlingTime == pytest.approx(hand.SettlingTime, rel=0.01), ch
        assert info[ch].RiseTime == pytest.approx(hand.RiseTime, rel=0.01), ch


def test_the_55_degree_run_of_the_sliding_mode_needs_the_larger_reaching_time():
    """Why the run matters: the reaching time grows with |s0| = c * tilt, so the
    roll's settling from 55 degrees is not that from 15 (the published 2.69 s sits
    between the two sign-law runs in SI units only with the reaching phase)."""
    c, k1, k2 = GAIN_TABLES["5.15"]["roll"]
    t = np.linspace(0, 15, 15001)
    e15, tr15 = _reaching_law_error(t, -15 * DEG, c, k1, k2)
    e55, tr55 = _reaching_law_error(t, -55 * DEG, c, k1, k2)
    assert tr55 > tr15 + 0.5
    runs = {run: stepinfo(_run(rd.AS_PRINTED["smc"].replace(run=run)))["phi"] for run in (15, 55)}
    assert runs[15].SettlingTime == pytest.approx(
        stepinfo(-e15, t, yfinal=0.0, yinit=15 * DEG).SettlingTime, rel=0.01)
    assert runs[55].SettlingTime == pytest.approx(
        stepinfo(-e55, t, yfinal=0.0, yinit=55 * DEG).SettlingTime, rel=0.01)


# -----------------------------------------------------------------------------
# disturbances = none
# -----------------------------------------------------------------------------
def test_an_undisturbed_run_is_the_disturbed_one_where_the_pulses_do_not_reach():
    """Sliding mode from 15 degrees: with and without section 5.3's pulses the runs
    agree up to the first onset (5 s), the pitch and yaw throughout (the law
    decouples the channels), and the roll up to its pulse (7 s).  The roll
    torque's acceleration, 0.0367 N m / Ixx = 4.9 rad/s^2, exceeds k1 = 0.6 rad/s^2:
    the sign law cannot hold the sliding surface through it, so the roll leaves
    its 2 % band after 7 s (Table 5.11's roll settles at 2.69 s)."""
    base = rd.AS_PRINTED["smc"].replace(run=15)
    quiet, pulsed = _run(base.replace(disturbances="none")), _run(base.replace(disturbances="pulses"))
    assert ROLL_TORQUE / THESIS_PARAMS.Ixx > GAIN_TABLES["5.15"]["roll"][1]
    before = quiet.t < 5.0
    np.testing.assert_allclose(pulsed.x[before], quiet.x[before], rtol=0, atol=1e-12)
    for ch in ("theta", "psi"):     # to 1e-6 rad, 4 orders below their 2 % band: the
        # roll's excursion reaches them only through the coupling terms the sign law
        # cancels between its chattering switches
        np.testing.assert_allclose(pulsed[ch], quiet[ch], rtol=0, atol=1e-6)
    roll_before = quiet.t < 7.0
    np.testing.assert_allclose(np.asarray(pulsed["phi"])[roll_before],
                               np.asarray(quiet["phi"])[roll_before], rtol=0, atol=1e-9)
    iq, ip = stepinfo(quiet), stepinfo(pulsed)
    for ch in ("theta", "psi"):     # to 1e-3 s or pp: below the tables' two decimals
        for m in rd.SCORED_METRICS:
            assert getattr(ip[ch], m) == pytest.approx(getattr(iq[ch], m), rel=1e-4, abs=1e-3)
    assert iq["phi"].SettlingTime < 7.0 < ip["phi"].SettlingTime
    # the altitude pulse at 5 s comes before the altitude settles: it shows
    assert not np.allclose(pulsed["z"], quiet["z"], atol=1e-6)


def test_the_undisturbed_backstepping_angles_are_the_disturbed_ones(bs_runs):
    """Backstepping as reproduced, from 15 degrees: section 5.2's altitude pulse (7 s)
    leaves every angle entry of Tables 5.6-5.8 as it is, though the yaw settles
    after it (7.8 s): the pulse acts on the altitude's error only."""
    (_, quiet), (_, pulsed) = bs_runs["15"], bs_runs["15 pulses"]
    before = quiet.t < 7.0
    np.testing.assert_allclose(pulsed.x[before], quiet.x[before], rtol=0, atol=1e-12)
    iq, ip = stepinfo(quiet), stepinfo(pulsed)
    assert iq["psi"].SettlingTime > 7.0
    for ch in ("phi", "theta", "psi"):
        np.testing.assert_allclose(pulsed[ch], quiet[ch], rtol=0, atol=1e-6)
        for m in rd.SCORED_METRICS:
            assert getattr(ip[ch], m) == pytest.approx(getattr(iq[ch], m), rel=1e-6, abs=1e-6)


# -----------------------------------------------------------------------------
# supply = unbounded, a5 = unit: the linear error system (python-control)
# -----------------------------------------------------------------------------
def test_the_unbounded_backstepping_with_unit_a5_is_its_linear_error_system(bs_runs):
    """Eqs 4.34-4.40 with Table 5.10's A1..A4 and A5 = I on an unbounded supply,
    from 15 degrees: each angle is the output of its error system
    ``z1' = -a1 z1 + z2, z2' = -z1 - a2 z2 + g z5, z5' = -g z2 - a5 z5`` (g: l/Ixx,
    l/Iyy, 1/Izz; z5 the wrench error; z(0) = (e0, a1 e0, (1 + a1 a2) e0 / g) from
    rest at hover),
    simulated by python-control; and the altitude, whose g = cos(phi) cos(theta) / m
    is linear only about level flight, settles and rises within 3 % of its
    linearisation (g = 1/m)."""
    import control

    _reading, r = bs_runs["15"]
    g510 = GAIN_TABLES["5.10"]
    a5 = 1.0
    p = THESIS_PARAMS
    outer = {"phi": g510["A1"][0], "theta": g510["A1"][1], "psi": g510["A3"][0], "z": g510["A3"][1]}
    inner = {"phi": g510["A2"][0], "theta": g510["A2"][1], "psi": g510["A4"][0], "z": g510["A4"][1]}
    # G = diag(l/Ixx, l/Iyy, 1/Izz, cos(phi) cos(theta)/m): U2, U3 are the rotor pairs'
    # thrust differences, U4 the yaw torque (eqs 3.26, 3.35)
    gain = {"phi": p.arm_length / p.Ixx, "theta": p.arm_length / p.Iyy, "psi": 1 / p.Izz,
            "z": 1 / p.mass}
    start = {"phi": 15 * DEG, "theta": 15 * DEG, "psi": 15 * DEG, "z": 3.0}
    target = {"phi": 0.0, "theta": 0.0, "psi": 0.0, "z": 4.0}
    info = stepinfo(r)
    for ch in ("phi", "theta", "psi", "z"):
        a1, a2, g = outer[ch], inner[ch], gain[ch]
        A = np.array([[-a1, 1.0, 0.0], [-1.0, -a2, g], [0.0, -g, -a5]])
        sys = control.ss(A, np.zeros((3, 1)), [[-1.0, 0.0, 0.0]], [[0.0]])
        e0 = target[ch] - start[ch]
        lin = control.initial_response(sys, r.t, [e0, a1 * e0, (1 + a1 * a2) * e0 / g])
        y = target[ch] + np.asarray(lin.outputs).ravel()
        hand = stepinfo(y, r.t, yfinal=target[ch], yinit=start[ch])
        if ch != "z":
            assert np.max(np.abs(np.asarray(r[ch]) - y)) < 1e-4 * abs(e0), ch
            tol = 1e-3
        else:
            tol = 0.03
        assert info[ch].SettlingTime == pytest.approx(hand.SettlingTime, rel=tol), ch
        assert info[ch].RiseTime == pytest.approx(hand.RiseTime, rel=tol), ch


# -----------------------------------------------------------------------------
# supply = 0 V floor: eq 3.24 with the voltages clipped
# -----------------------------------------------------------------------------
def _applied_voltages(result, n=20):
    """The mean voltage each motor received over windows of ``n`` samples, from eq
    3.24 integrated over the window and the rotor speeds at its ends, and the mean
    command over the same windows (trapezoids)."""
    r0, r1, r2, r3 = THESIS_PARAMS.motor_coefficients
    t = result.t
    W = np.column_stack([np.asarray(result[f"Omega{i}"]) for i in range(1, 5)])
    drag = r0 + r1 * W + r2 * W**2

    def integral(y, a, b):
        return _trapezoid(y[a:b + 1], t[a:b + 1], axis=0)

    edges = range(0, len(t) - n, n)
    got = np.array([(W[a + n] - W[a] + integral(drag, a, a + n)) / (r3 * (t[a + n] - t[a]))
                    for a in edges])
    asked = np.array([integral(result.u, a, a + n) / (t[a + n] - t[a]) for a in edges])
    floored = np.array([integral(np.maximum(result.u, 0.0), a, a + n) / (t[a + n] - t[a])
                        for a in edges])
    return got, asked, floored


def test_the_0_v_floor_keeps_every_voltage_at_or_above_0_and_the_unbounded_supply_brakes(bs_runs):
    """From 55 degrees the law commands negative (braking) voltages on either
    supply; the motors receive them on the unbounded one (eq 3.24 read back from
    the rotor speeds gives the commands) and never below 0 V on the floor."""
    (_, free), (_, floor) = bs_runs["55"], bs_runs["55 floor"]
    assert free.u.min() < -10 and floor.u.min() < -10          # both laws ask for braking
    got, asked, _ = _applied_voltages(free)
    # (in the first second from 55 degrees the command swings by kilovolts within a
    # window, faster than its samples resolve)
    late = slice(50, None)
    np.testing.assert_allclose(got[late], asked[late], rtol=0.02, atol=1.0)
    assert got.min() < -10                                       # received: below 0
    got, asked, floored = _applied_voltages(floor)
    assert got.min() > -1e-6 * np.abs(got).max()                 # never below 0
    np.testing.assert_allclose(got[late], floored[late], rtol=0.02, atol=1.0)
    assert np.abs(got - asked).max() > 10                        # the floor acted
    # the floor is what moves the altitude's rise (Table 5.9: 3.98 s)
    pub = CHANNEL_TABLES["5.9"][2]["Backstepping"]["RiseTime"]
    floor15 = _run(rd.REPRODUCTION["backstepping"].replace(supply="0 V floor"))
    assert floor15.u.min() < 0
    assert stepinfo(floor15)["z"].RiseTime < 0.7 * pub < stepinfo(bs_runs["15"][1])["z"].RiseTime


# -----------------------------------------------------------------------------
# what the issue must show, against the published tables
# -----------------------------------------------------------------------------
def test_backstepping_as_reproduced_is_within_3_percent_of_tables_5_6_to_5_9():
    s = rd.score_reading(rd.REPRODUCTION["backstepping"])
    times = [e for e in s.entries if e["metric"] in ("SettlingTime", "RiseTime")]
    assert len(times) == 8
    for e in times:
        assert e["ours"] == pytest.approx(e["thesis"], rel=0.03), e
    for e in s.entries:
        if e["metric"] == "Overshoot":
            assert e["ours"] < 0.1, e                   # published: 0 %


def test_sliding_mode_as_printed_from_55_degrees_is_closest_to_tables_5_11_to_5_14():
    """The law as printed from 55 degrees: a mean per-entry distance of 0.108 (to
    three digits; the audit's 0.107), below the degree reading from 15 degrees
    (0.114, the reading of the study's first pass) and the law as printed from 15
    degrees (0.139) by more than the tie."""
    printed = rd.score_reading(rd.AS_PRINTED["smc"])
    assert round(printed.distance, 3) <= 0.108
    first_pass = rd.score_reading(rd.AS_PRINTED["smc"].replace(
        error_units="deg", run=15, disturbances="pulses"))
    printed_15 = rd.score_reading(rd.AS_PRINTED["smc"].replace(run=15, disturbances="pulses"))
    assert printed.distance < first_pass.distance - rd.TIE
    assert printed.distance < printed_15.distance - rd.TIE


# -----------------------------------------------------------------------------
# the disturbance placement: onsets, direction, shape (disturbed readings only)
# -----------------------------------------------------------------------------
# the onsets [s] as the thesis's text states them (section 5.2: "the disturbances at
# time 7sec" on the altitude; section 5.3: the altitude "at the time (5 sec)" and the
# roll "at the time of (7 sec)")
STATED = {"backstepping": {"fz": 7.0}, "smc": {"fz": 5.0, "tx": 7.0}}
OTHER = {"backstepping": STATED["smc"], "smc": STATED["backstepping"]}


def _acting(scenario):
    return {d.channel: d for d in scenario.disturbances if d.magnitude != 0}


def test_the_disturbance_sizes_are_ten_percent_of_the_hover_thrust():
    """Table 3.1: m = 0.65 kg, g = 9.81 m/s^2, l = 0.23 m; 10 % of the weight on the
    altitude, 10 % of one rotor's hover thrust at the arm on the roll (no table of
    chapter 5 enters)."""
    assert Z_FORCE == pytest.approx(-0.1 * 0.65 * 9.81, rel=1e-6)
    assert ROLL_TORQUE == pytest.approx(0.1 * (0.65 * 9.81 / 4) * 0.23, rel=1e-6)


def test_the_placement_is_crossed_with_the_disturbed_readings_only():
    """Every disturbed law reading in every placement: 2 onsets x 2 altitude
    directions x 2 shapes, x 2 roll signs where a roll disturbance acts (section
    5.3's onsets): 4 + 8 = 12; an undisturbed reading has no placement."""
    for law in ("backstepping", "smc"):
        rs = rd.readings(law)
        quiet = [r for r in rs if not r.disturbed]
        loud = [r for r in rs if r.disturbed]
        assert all(not set(r.as_dict) & set(rd.PLACEMENT) for r in quiet)
        assert len(loud) == 12 * len(quiet)
        by_law_reading = {}
        for r in loud:
            key = tuple((k, v) for k, v in r.options if k not in rd.PLACEMENT)
            by_law_reading.setdefault(key, []).append(r)
        assert len(by_law_reading) == len(quiet)
        assert all(len(v) == 12 for v in by_law_reading.values())
        for r in loud:
            o, acting = r.as_dict, _acting(r.scenario())
            onsets = STATED[law] if o["onsets"] == "stated" else OTHER[law]
            assert {ch: d.start for ch, d in acting.items()} == onsets, r.label
            assert ("roll_sign" in o) == ("tx" in onsets), r.label
            assert acting["fz"].magnitude == pytest.approx(
                Z_FORCE if o["z_sign"] == "down" else -Z_FORCE)
            if "tx" in acting:
                assert acting["tx"].magnitude == pytest.approx(
                    ROLL_TORQUE if o["roll_sign"] == "+" else -ROLL_TORQUE)
            for d in acting.values():
                assert d.duration == (math.inf if o["shape"] == "step" else PULSE)
    assert rd.REPRODUCTION["backstepping"] in rd.readings("backstepping")
    assert rd.AS_PRINTED["smc"] in rd.readings("smc")


def _reaching_altitude_step(t, c, k2):
    """Step response of ``1 / ((p + k2)(p + c))``: the altitude [m per m/s^2] of a
    constant acceleration while the sign law is reaching (s' = -k1 - k2 s + a)."""
    t = np.maximum(t, 0.0)
    return (1 - (c * np.exp(-k2 * t) - k2 * np.exp(-c * t)) / (c - k2)) / (c * k2)


def test_the_altitude_pulse_is_the_impulse_response_of_the_reaching_phase():
    """Sliding mode as printed from 15 degrees: the altitude reaches its surface at
    ``ln(1 + k2 c |e0| / k1) / k2`` = 7.2 s (Table 5.15: c = 600, k1 = 8.5,
    k2 = 0.5; e0 = 1 m), so section 5.3's altitude disturbance at 5 s acts during
    the reaching phase, where the law leaves ``s' = -k1 - k2 s - d/m``,
    ``e' = -c e + s``: linear in the disturbance.  Its effect on the altitude is
    then the convolution of ``d/m`` with the impulse response, here in closed form
    (a pulse: the difference of two step responses, a step: one), and the upward
    force gives the mirror image of the downward one."""
    c, k1, k2 = GAIN_TABLES["5.15"]["altitude"]
    assert math.log(1 + k2 * c * 1.0 / k1) / k2 > 7.0
    base = rd.AS_PRINTED["smc"].replace(run=15, disturbances="pulses", onsets="stated",
                                        roll_sign="+")
    quiet = _run(rd.AS_PRINTED["smc"].replace(run=15))
    t, a = quiet.t, Z_FORCE / THESIS_PARAMS.mass
    window = (t > 4.0) & (t < 7.0)      # before the surface is reached
    scale = abs(a) * PULSE * PULSE      # the size of the response to the pulse: ~ a T^2
    for z_sign, sign in (("down", 1.0), ("up", -1.0)):
        for shape in ("pulse", "step"):
            r = _run(base.replace(z_sign=z_sign, shape=shape))
            dz = np.asarray(r["z"]) - np.asarray(quiet["z"])
            hand = _reaching_altitude_step(t - 5.0, c, k2)
            if shape == "pulse":
                hand = hand - _reaching_altitude_step(t - 5.0 - PULSE, c, k2)
            hand = sign * a * hand
            assert np.max(np.abs(dz[window] - hand[window])) < 1e-3 * max(
                scale, np.max(np.abs(hand[window]))), (z_sign, shape)
            assert np.max(np.abs(dz[window])) > 0.5 * np.max(np.abs(hand[window])) > 0


def test_the_roll_sign_mirrors_the_backstepping_roll():
    """Backstepping as reproduced (its angle channels are the linear error system,
    above) with section 5.3's onsets (the ``swapped`` reading): the roll torque of
    either sign at 7 s moves the roll by opposite amounts, and the altitude force
    at 5 s leaves the roll where it was (the law decouples the channels)."""
    base = rd.REPRODUCTION["backstepping"].replace(disturbances="pulses", onsets="swapped",
                                                    z_sign="down", shape="pulse")
    quiet = _run(rd.REPRODUCTION["backstepping"])
    plus, minus = (_run(base.replace(roll_sign=sg)) for sg in ("+", "-"))
    d_plus = np.asarray(plus["phi"]) - np.asarray(quiet["phi"])
    d_minus = np.asarray(minus["phi"]) - np.asarray(quiet["phi"])
    before = quiet.t < 7.0
    assert np.max(np.abs(d_plus[before])) < 1e-9
    peak = np.max(np.abs(d_plus))
    assert peak > 1e-3                                           # rad: the torque shows
    assert np.max(np.abs(d_plus + d_minus)) < 1e-3 * peak        # the mirror image
    assert d_plus[np.argmax(np.abs(d_plus))] > 0                 # positive torque, positive roll
