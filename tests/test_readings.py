"""Tests for quadctl.thesis.readings (the reading study).

Oracles: the issue metric computed by hand from a few numbers, the published
tables themselves (quadctl.thesis.published), and the thesis's statements
the disturbance sizes are derived from (Table 5.9's 7.42 s altitude settling
with the pulse at 7 s; Table 5.11's 2.69 s roll settling with the pulse at 7 s).
"""

from __future__ import annotations

import math

import pytest

from quadctl.stepresponse import stepinfo
from quadctl.simulation import simulate
from quadctl.thesis import readings as rd
from quadctl.thesis.published import CHANNEL_TABLES
from quadctl.thesis.scenarios import ROLL_TORQUE, Z_FORCE


def _expected_count(law, space):
    n = math.prod(len(v) for v in space.values())
    if law == "backstepping":   # supply and A5 only at the voltage level
        voltage = sum(1 for level, _ in space["design"] if level == "voltage")
        n = n // len(space["design"]) // (len(space["supply"]) * len(space["a5"]))
        n *= voltage * len(space["supply"]) * len(space["a5"]) + len(space["design"]) - voltage
    if "disturbances" in space:  # the disturbed half in each of its 12 placements
        n = n // 2 + (n // 2) * 12
    return n


def test_every_combination_is_enumerated_once():
    for law, space in rd.READING_SPACE.items():
        rs = rd.readings(law)
        assert len(rs) == _expected_count(law, space)
        assert len(set(rs)) == len(rs)
        # each reading is a distinct simulation: law, sampling, plant, gains or scenario
        # (the law and the plant built once per distinct law or plant options)
        laws, plants = {}, {}
        keys = set()
        for r in rs:
            lk = (tuple(r.law_options().items()), r.as_dict.get("a5"))
            if lk not in laws:
                c = r.controller()
                laws[lk] = (c.structure_key(), c.gains)
            pk = tuple(sorted(r.plant_options().items()))
            if pk not in plants:
                plants[pk] = r.model().structure_key()
            keys.add((laws[lk], r.sample_and_hold, plants[pk], repr(r.scenario())))
        assert len(keys) == len(rs)
    quick = rd.readings("pid", quick=True)
    assert set(quick) <= set(rd.readings("pid"))
    assert rd.QUADCTL_VARIANTS["pid"] in quick
    for law in rd.LAWS:
        assert rd.AS_PRINTED[law] in rd.readings(law)
        assert rd.QUADCTL_VARIANTS[law] in rd.readings(law)


def test_as_printed_readings_are_the_printed_laws():
    pid = rd.AS_PRINTED["pid"].controller()
    assert (pid.loop_output, pid.gravity, pid.form, pid.derivative_filter) == \
        ("wrench", "none", "parallel", None)
    bs = rd.AS_PRINTED["backstepping"].controller()
    assert (bs.level, bs.z5) == ("voltage", "wrench")
    smc = rd.AS_PRINTED["smc"]
    assert smc.controller().switching == "sign" and not smc.sample_and_hold


def test_fidelity_by_hand():
    entries = [
        dict(channel="phi", metric="SettlingTime", thesis=2.0, ours=4.0),
        dict(channel="phi", metric="SettlingTime", thesis=3.0, ours=1.5),
        dict(channel="z", metric="RiseTime", thesis=1.0, ours=1.0),
        dict(channel="z", metric="Overshoot", thesis=10.0, ours=4.0),
        dict(channel="z", metric="Overshoot", thesis=0.0, ours="unstable (t = 1.00 s)"),
    ]
    f = rd.fidelity(entries)
    assert f["settling"] == pytest.approx(math.log(2.0))
    assert f["rise"] == 0.0
    assert f["overshoot"] == math.inf
    # distances: 0.5, 0.5, 0, 0.6, 1
    assert f["distance"] == pytest.approx((0.5 + 0.5 + 0 + 0.6 + 1.0) / 5)


def test_law_entries_are_the_published_ones():
    n = sum(len(cols) * len(rd.SCORED_METRICS)
            for sec, _, cols in CHANNEL_TABLES.values() if sec == "pid")
    assert len(rd.law_entries("pid")) == n == 36
    for tab, ch, col, metric, value in rd.law_entries("backstepping"):
        assert CHANNEL_TABLES[tab][2][col][metric] == value


@pytest.mark.study
def test_backstepping_as_printed_reproduces_tables_5_6_to_5_9(ranked_readings):
    """Eqs 4.34-4.40 as printed with Table 5.10's gains (A5 = I, no supply limit,
    15 degrees, undisturbed): every settling and rise time of Tables 5.6-5.9
    within 3 %, and the closest reading, clearly closer than the law as printed
    on the 55-degree run."""
    scores = ranked_readings("backstepping")
    best = scores[0]
    assert best.reading == rd.REPRODUCTION["backstepping"] == rd.chosen("backstepping",
                                                                        scores).reading
    assert best.reading.law_options() == rd.AS_PRINTED["backstepping"].law_options()
    for e in best.entries:
        if e["metric"] != "Overshoot":
            assert abs(e["ours"] / e["thesis"] - 1) < 0.03, e
    printed = next(s for s in scores if s.reading == rd.AS_PRINTED["backstepping"])
    assert best.distance < printed.distance - rd.TIE
    table = rd.ranking_table("backstepping", scores)
    assert table.cells[0][-1] == "used"
    assert len(table.cells) == len(scores)


@pytest.mark.study
def test_the_reproduction_readings_are_the_chosen_ones(ranked_readings):
    """Sliding mode: the switching, sampling and disturbance readings score
    within TIE of each other on each run and in each units where no roll torque
    acts (undisturbed, or section 5.2's altitude-only onsets: the sign law rejects
    an altitude force below k1 once on its surface), every reading with section
    5.3's roll torque at 7 s scores worse than the same reading undisturbed by
    more than TIE (4.9 rad/s^2 > k1: the roll leaves its band after 7 s, and Table
    5.11 says it settled at 2.69 s), the 55-degree run
    is clearly closer than the 15-degree one, so the reproduction is the law as
    printed from 55 degrees; PID: the
    reproduction's reading (acceleration output) is closer to Tables 5.1-5.4
    than eqs 4.7-4.10 as printed and than quadctl's wrench-output PID, and
    its overshoots are within 5 pp on average."""
    smc = ranked_readings("smc")
    assert rd.chosen("smc", smc).reading == rd.REPRODUCTION["smc"] == rd.AS_PRINTED["smc"]
    by_run, quiet = {}, {}
    for s in smc:
        o = s.reading.as_dict
        if "roll" in s.reading.onsets:
            continue
        by_run.setdefault((o["run"], o["error_units"]), []).append(s.distance)
        if not s.reading.disturbed:
            quiet[s.reading] = s.distance
    for key, d in by_run.items():
        assert max(d) - min(d) < rd.TIE, key
    for s in smc:
        if "roll" in s.reading.onsets:
            undisturbed = s.reading.replace(disturbances="none")
            plain = rd.Reading("smc", tuple((k, v) for k, v in undisturbed.options
                                            if k not in rd.PLACEMENT))
            assert s.distance > quiet[plain] + rd.TIE, s.reading.label
    assert max(by_run[(55, "rad")]) < min(min(by_run[(15, u)]) for u in ("rad", "deg")) - rd.TIE
    quick = {s.reading: s for s in ranked_readings("pid", quick=True)}  # the study's ranking

    def score(reading):
        return quick[reading] if reading in quick else rd.score_reading(reading)

    ours = score(rd.REPRODUCTION["pid"])
    for other in (rd.AS_PRINTED["pid"], rd.QUADCTL_VARIANTS["pid"]):
        assert ours.distance < score(other).distance - 0.05
    assert ours.overshoot <= 5.0
    assert rd.REPRODUCTION["pid"] in rd.readings("pid", quick=True)


@pytest.mark.study  # estimates the study's disturbance sizes (bisections over simulations)
def test_what_the_tables_would_imply_is_not_what_is_flown():
    """The sizes flown are stated (10 % of the hover thrust), not the estimates: the
    estimated altitude pulse makes the backstepping altitude re-enter its band at
    Table 5.9's 7.42 s (to 0.3 s: the pulse just reaches the band edge, where the
    re-entry time is steep in the size), and below the estimated roll bound the
    sliding-mode roll stays in its band after 7 s (Table 5.11's roll settles at
    2.69 s); the stated sizes are larger than both."""
    est = rd.estimate_disturbances()
    assert Z_FORCE < 2 * est.z_force < 0                  # both downward [N]
    assert ROLL_TORQUE > 2 * est.roll_torque_max > 0
    # the degree reading (k1 in deg/s^2) rejects less
    deg = rd.estimate_disturbances(smc=rd.AS_PRINTED["smc"].replace(error_units="deg"))
    assert 0 < deg.roll_torque_max < est.roll_torque_max
    bs = rd.PULSE_SIZING["backstepping"]
    # just above the estimate the pulse takes the altitude out of its band (at the
    # estimate it only touches the edge) and it re-enters near Table 5.9's 7.42 s
    r = simulate(bs.model(), bs.controller(), bs.scenario(z_force=1.001 * est.z_force))
    assert stepinfo(r)["z"].SettlingTime == pytest.approx(
        CHANNEL_TABLES["5.9"][2]["Backstepping"]["SettlingTime"], abs=0.3)
    smc = rd.PULSE_SIZING["smc"]
    r = simulate(smc.model(), smc.controller(),
                 smc.scenario(roll_torque=0.5 * est.roll_torque_max))
    assert stepinfo(r)["phi"].SettlingTime < rd.ROLL_PULSE_AT
    r = simulate(smc.model(), smc.controller(), smc.scenario())
    assert stepinfo(r)["phi"].SettlingTime > rd.ROLL_PULSE_AT


def _ranked(scores):
    return [(s.reading, s.distance, s.settling, s.rise, s.overshoot, s.peak_command,
             repr(s.entries)) for s in scores]


@pytest.mark.slow       # 4 s: the same readings scored three ways
def test_the_ranking_is_the_same_wherever_the_readings_are_scored(monkeypatch):
    """In other processes (the study's pool of workers), through a map-like callable or
    here one after the other: the same scores, bit for bit, in the same order."""
    from concurrent.futures import ProcessPoolExecutor

    every = rd.readings

    def some(law, quick=False):   # every sixth reading and the kept ones: the same mechanism
        rs = every(law, quick=quick)
        return tuple(dict.fromkeys(rs[::6] + tuple(rd._kept(law))))

    monkeypatch.setattr(rd, "readings", some)
    here = _ranked(rd.rank_readings("backstepping"))
    with ProcessPoolExecutor(2) as pool:
        assert _ranked(rd.rank_readings("backstepping", workers=pool)) == here
    assert _ranked(rd.rank_readings("backstepping", workers=map)) == here


def test_pid_gain_sets_batched_as_three_runs():
    """The reading study runs Table 5.5's three gain sets in one batch: the same
    numbers as one simulation per gain set."""
    r = rd.REPRODUCTION["pid"]
    s = rd.score_reading(r)
    runs = {col: simulate(r.model(), r.controller(p), r.scenario())
            for col, p in rd.PID_COLUMNS.items()}
    for e in s.entries:
        v = stepinfo(runs[e["column"]])[e["channel"]]
        assert not v.unstable and repr(e["ours"]) == repr(float(getattr(v, e["metric"]))), e


def test_reading_validation():
    with pytest.raises(ValueError, match="law"):
        rd.readings("lqr")
    with pytest.raises(ValueError, match="law"):
        rd.Reading("lqr", ())
    with pytest.raises(ValueError, match="law"):
        rd.rank_readings("lqr")
    with pytest.raises(TypeError, match="smc must be a Reading of the smc law"):
        rd.estimate_disturbances(smc=rd.AS_PRINTED["pid"])


def test_the_readings_of_one_loop_scored_together_are_scored_as_one_by_one():
    """score_readings runs the readings that differ only in their disturbances (the
    placement readings) in one compiled call: the same scores as one score_reading
    each, bit for bit."""
    for law in ("backstepping", "smc"):
        key = rd._loop_key(rd.AS_PRINTED[law].replace(run=15))
        group = [r for r in rd.readings(law) if rd._loop_key(r) == key]
        assert len(group) == 13           # undisturbed, and 12 placements
        together = rd.score_readings(group)
        for r, s in zip(group, together):
            one = rd.score_reading(r)
            assert s.reading == r
            assert (s.distance, s.peak_command, repr(s.entries)) == \
                (one.distance, one.peak_command, repr(one.entries)), r.label
