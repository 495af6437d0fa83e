"""Regions of attraction (quadctl.campaigns.roa).

Oracles: single simulations of grid points (quadctl.simulate), a
destabilizing gain that recovers nowhere, the geometry of the "largest
recoverable tilt" on hand-made grids, and a physical fact of the clipped
allocation: with a thrust-to-weight ratio of 2, a quadrotor tilted 45 deg in
roll and pitch (cos 45 cos 45 = 1/2) is held in the air by every rotor at its
limit, which leaves no torque to level it; the priority allocation keeps the
torques and recovers.
"""

import math

import numpy as np
import pytest

import quadctl as qc
from quadctl.campaigns import RegionOfAttraction, default_template, region_of_attraction

PID = qc.PID.preset("apso")
SHORT = default_template(t_final=4.0)


@pytest.fixture(scope="module")
def roa():
    unstable = qc.PID(PID.gains.replace(roll_kp=-PID.gains.roll_kp))
    return region_of_attraction({"PID": PID, "PID, unstable": unstable},
                                roll=[-20, 0, 20, 40], pitch=[0, 20], scenario=SHORT, workers=1)


def test_grid_points_agree_with_single_simulations(roa):
    assert roa.recovered["PID"].shape == (2, 4)
    for i, p in enumerate(roa.pitch):
        for j, r in enumerate(roa.roll):
            sc = SHORT.replace(x0={"phi": math.radians(r), "theta": math.radians(p), "z": 3.0})
            run = qc.simulate(qc.QuadrotorModel(), PID, sc)
            assert roa.cost["PID"][i, j] == pytest.approx(run.cost, rel=1e-12)
            assert roa.diverged["PID"][i, j] == run.diverged


def test_a_destabilizing_gain_recovers_only_from_level_roll(roa):
    rec = roa.recovered["PID, unstable"]
    # roll starts at zero only in column 1, and a zero roll is an equilibrium of the roll loop
    assert not rec[:, [0, 2, 3]].any()
    assert roa.diverged["PID, unstable"][:, [0, 2, 3]].all()
    assert roa.largest_tilt("PID, unstable") == 0.0
    assert roa.largest_tilt("PID") == 40.0


def _handmade(ok):
    a = np.array([0.0, 10.0, 20.0, 30.0])
    ok = np.asarray(ok, bool)
    return RegionOfAttraction(labels=("law",), roll=a, pitch=a, others={},
                              recovered={"law": ok}, diverged={"law": ~ok},
                              cost={"law": np.zeros(ok.shape)},
                              saturated_fraction={"law": np.zeros(ok.shape)})


def test_largest_tilt_is_the_largest_square_that_recovers():
    ok = np.ones((4, 4), bool)
    ok[3, 1] = False  # pitch 30, roll 10 fails
    r = _handmade(ok)
    assert r.largest_tilt("law") == 20.0
    assert r.largest_tilt("law", diagonal=True) == 30.0
    ok[0, 0] = False
    assert math.isnan(_handmade(ok).largest_tilt("law"))
    with pytest.raises(KeyError, match="no law"):
        r.largest_tilt("other")


def test_rotor_limits_and_the_priority_allocation():
    lim = qc.QuadrotorParams(omega_max=round(2 ** 0.5 * qc.QuadrotorParams().hover_speed))
    smc = qc.SlidingMode()
    roa = region_of_attraction({"clip": (qc.QuadrotorModel(), smc, lim),
                                "priority": (qc.QuadrotorModel(allocation="priority"), smc, lim),
                                "ideal": (qc.QuadrotorModel(ideal_actuators=True), smc)},
                               roll=[30, 50], pitch=[50], scenario=default_template(), workers=2)
    assert not roa.recovered["clip"][0, 1] and not roa.diverged["clip"][0, 1]
    assert roa.saturated_fraction["clip"][0, 1] > 0.9
    assert roa.recovered["priority"].all() and roa.recovered["ideal"].all()


def test_table_heatmap_and_other_states(roa):
    tab = roa.table()
    assert [r[0] for r in tab.rows] == ["PID", "PID, unstable"]
    assert tab.rows[0][1] == 40.0
    fig = roa.heatmap()
    assert len([a for a in fig.axes if a.get_visible()]) == 2
    # the colours are named: one figure legend, its patches the colour map's colours
    (legend,) = fig.legends
    from matplotlib.colors import to_hex

    got = {t.get_text(): to_hex(h.get_facecolor()) for t, h in
           zip(legend.get_texts(), legend.legend_handles)}
    assert got == {"recovered": "#2ca02c", "not settled (none diverged)": "#ffbf00",
                   "diverged": "#d62728"}
    r2 = region_of_attraction({"PID": PID}, roll=[0, 20], pitch=[0], scenario=SHORT,
                              others={"dpsi": [0.0, 1.0]}, workers=1)
    assert r2.recovered["PID"].shape == (1, 2, 2)
    assert "dpsi" in r2.table().caption


@pytest.mark.parametrize("kw, exc, match", [
    (dict(laws={}), TypeError, "non-empty mapping"),
    (dict(laws={"x": 3}), TypeError, "laws\\['x'\\]"),
    (dict(roll=[0, 95]), ValueError, "between -90 and 90"),
    (dict(roll=[10, 0]), ValueError, "increasing"),
    (dict(others={"phi": [0.1]}), ValueError, "grid itself"),
])
def test_bad_arguments(kw, exc, match):
    kw = {"laws": {"PID": PID}, "roll": [0.0], "scenario": SHORT, **kw}
    with pytest.raises(exc, match=match):
        region_of_attraction(kw.pop("laws"), **kw)
