"""The cost a run integrates by default: eq 5.1 on an attitude scenario, the
position-tracking ISE on a trajectory.

The oracles are numpy trapezoids of the squared errors taken from each
result's own arrays (references minus states), not numbers the library
printed: the in-loop integral (an extra RK4 state) and the trapezoid rule of
the samples agree to O(dt^2).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import quadctl as qc
from quadctl.controllers.position import PositionController
from quadctl.costs import Cost, get_cost
from quadctl.trajectories import figure_eight

_trapezoid = getattr(np, "trapezoid", None) or np.trapz

pytestmark = pytest.mark.xdist_group("tracking_cost")   # one worker builds the fixtures once

MODEL = qc.QuadrotorModel()
THESIS = Cost.thesis().name
TRACKING = Cost.tracking().name

# O(dt^2) at dt = 1 ms: relative agreement of the RK4-integrated and the
# sampled integral (measured below 1e-6 on these runs; the bound has margin)
REL = 1e-5


def _sq_errors(r, states):
    return sum((r.reference(c) - r[c]) ** 2 for c in states)


# -- (a) eq 5.1 on a tilt scenario is what it always was ----------------------
@pytest.fixture(scope="module")
def tilt_run():
    return qc.simulate(MODEL, qc.PID.preset("apso"), qc.Scenario.tilt(15, t_final=2.0))


def test_tilt_defaults_to_eq_5_1(tilt_run):
    r = tilt_run
    assert r.cost_name == THESIS
    assert qc.Scenario.tilt(15).default_cost == Cost.thesis()
    L = 0.25 * _sq_errors(r, ("phi", "theta", "psi", "z"))
    oracle = float(_trapezoid(L, r.t))
    assert oracle > 1e-3   # a real recovery, not a zero
    assert r.cost == pytest.approx(oracle, rel=REL)
    # Cost.evaluate is the trapezoid of the same samples: equal to round-off
    assert Cost.thesis().evaluate(r) == pytest.approx(oracle, rel=1e-12)
    assert "cost = " in repr(r)   # eq 5.1 keeps the repr it had


def test_zero_position_weights_leave_every_cost_as_it_was(tilt_run):
    # explicit zero weights on x and y are the default weights, bit for bit
    sc = qc.Scenario.tilt(15, t_final=2.0)
    ctrl = qc.PID.preset("apso")
    for kind in ("ise", "iae", "itae", "itse"):
        plain = Cost(kind, weights={"phi": 1.0, "z": 2.0})
        zeros = Cost(kind, weights={"phi": 1.0, "z": 2.0, "x": 0.0, "y": 0.0})
        a = qc.simulate(MODEL, ctrl, sc, cost=plain)
        b = qc.simulate(MODEL, ctrl, sc, cost=zeros)
        assert a.cost == b.cost
    assert qc.simulate(MODEL, ctrl, sc, cost="thesis").cost == tilt_run.cost


def test_position_channels_are_weighed_in_the_loop(tilt_run):
    # without a position loop, the tilted vehicle drifts: x and y errors are not zero
    r = tilt_run
    sc = qc.Scenario.tilt(15, t_final=2.0)
    for ch in ("x", "y"):
        c = Cost("ise", weights={ch: 1.0}, name=f"ISE {ch}")
        run = qc.simulate(MODEL, qc.PID.preset("apso"), sc, cost=c)
        oracle = float(_trapezoid((r.reference(ch) - r[ch]) ** 2, r.t))
        assert oracle > 1e-6
        assert run.cost == pytest.approx(oracle, rel=REL)
        assert c.evaluate(run) == pytest.approx(oracle, rel=1e-12)
        assert f"cost (ISE {ch}) = " in repr(run)


# -- (b) the figure-eight tracking cost --------------------------------------
LAWS = {"PID": qc.PID(), "SMC": qc.SlidingMode(), "BS": qc.Backstepping(level="wrench")}


@pytest.fixture(scope="module")
def eight():
    # a 4 s figure-eight with a side push: every law leaves the path, each its own way
    # (unpushed, the model-based laws follow it to round-off and their costs are noise)
    return figure_eight().scenario(t_final=4.0, disturbances=[
        qc.Disturbance("fx", 0.5, start=2.5, duration=0.5),
        qc.Disturbance("fy", -0.3, start=3.0, duration=0.5)])


@pytest.fixture(scope="module")
def eight_runs(eight):
    return {k: qc.simulate(MODEL, PositionController(law), eight, label=k)
            for k, law in LAWS.items()}


def test_trajectory_scenario_defaults_to_tracking(eight):
    assert eight.default_cost == Cost.tracking()
    assert eight.default_cost.weight_vector().tolist() == [0, 0, 0, 1, 1, 1, 0]
    # a hand-made scenario whose x or y reference moves gets it too
    assert qc.Scenario(references={"y": qc.Sine(0.5, 0.2)}).default_cost == Cost.tracking()
    assert qc.Scenario(x0={"x": 1.0}, references={"x": 1.0}).default_cost == Cost.thesis()


def test_figure_eight_tracking_cost_is_the_position_ise(eight_runs):
    costs = {}
    for k, r in eight_runs.items():
        assert not r.diverged
        assert r.cost_name == TRACKING
        oracle = float(_trapezoid(_sq_errors(r, ("x", "y", "z")), r.t))
        assert r.cost == pytest.approx(oracle, rel=REL), k
        assert f"cost ({TRACKING}) = " in repr(r)
        costs[k] = r.cost
    # three laws, three different costs (at least 5 % apart)
    v = sorted(costs.values())
    assert all(b > 1.05 * a for a, b in itertools.pairwise(v)), costs


def test_batch_and_evaluate_cost_use_the_scenario_default(eight, eight_runs):
    ctrl = PositionController(LAWS["PID"])
    c = qc.evaluate_cost(MODEL, ctrl, eight, gains=[ctrl.gains, ctrl.gains])
    np.testing.assert_allclose(c.cost, eight_runs["PID"].cost, rtol=1e-12)
    rs = qc.simulate_batch(MODEL, ctrl, eight, params=[qc.QuadrotorParams()])
    assert rs[0].cost_name == TRACKING
    assert rs[0].cost == pytest.approx(eight_runs["PID"].cost, rel=1e-12)


def test_montecarlo_uses_the_scenario_default(eight, eight_runs):
    ctrl = PositionController(LAWS["PID"])
    mc = qc.montecarlo(MODEL, ctrl, eight, n=2, metrics=(), rotor=False, workers=1)
    np.testing.assert_allclose(mc.cost, eight_runs["PID"].cost, rtol=1e-12)


# -- (c) an explicit cost wins ---------------------------------------------
def test_explicit_cost_overrides_the_default(eight, eight_runs):
    ctrl = PositionController(LAWS["SMC"])
    r = qc.simulate(MODEL, ctrl, eight, cost="thesis")
    assert r.cost_name == THESIS
    oracle = float(_trapezoid(0.25 * _sq_errors(r, ("phi", "theta", "psi", "z")), r.t))
    assert r.cost == pytest.approx(oracle, rel=REL)
    assert r.cost != pytest.approx(eight_runs["SMC"].cost, rel=0.01)
    # a scenario's own cost is its default, and a call's cost= still wins over it
    x_only = eight.replace(cost=Cost("ise", weights={"x": 1.0}, name="ISE x"))
    assert "cost='ISE x'" in repr(x_only)
    rx = qc.simulate(MODEL, ctrl, x_only)
    assert rx.cost_name == "ISE x"
    assert rx.cost == pytest.approx(float(_trapezoid(_sq_errors(rx, ("x",)), rx.t)), rel=REL)
    assert qc.simulate(MODEL, ctrl, x_only, cost="tracking").cost == pytest.approx(
        eight_runs["SMC"].cost, rel=1e-12)
    assert eight.replace(cost="itae").default_cost == Cost("itae")
    assert get_cost("tracking") == Cost.tracking()
    # a tilt recovery scored by the tracking cost on request
    tilt = qc.simulate(MODEL, qc.PID(), qc.Scenario.tilt(15, t_final=1.0), cost="tracking")
    assert tilt.cost_name == TRACKING


def test_tracking_yaw_option():
    c = Cost.tracking(yaw=0.25)
    assert c.weights == {"phi": 0.0, "theta": 0.0, "psi": 0.25, "z": 1.0, "x": 1.0, "y": 1.0}
    assert c.name == "tracking ISE (x, y, z, psi)"


# -- (d) bad weights are refused, naming the field ---------------------------
@pytest.mark.parametrize("weights, field", [({"x": -1.0}, "x"), ({"y": math.nan}, "y"),
                                            ({"x": math.inf}, "x"), ({"y": "1"}, "y")])
def test_bad_position_weights(weights, field):
    with pytest.raises((ValueError, TypeError), match=rf"Cost.weights\['{field}'\]"):
        Cost("ise", weights=weights)


def test_bad_tracking_and_scenario_costs():
    with pytest.raises(ValueError, match="Cost.tracking: yaw"):
        Cost.tracking(yaw=-1.0)
    with pytest.raises(ValueError, match="Scenario.cost"):
        qc.Scenario(cost="eq 5.1")
    with pytest.raises(TypeError, match="Scenario.cost must be a Cost"):
        qc.Scenario(cost=1.0)


def test_structure_follows_what_the_cost_reads():
    # eq 5.1 reads four channels: the cost path of an attitude PID still leaves x, y out;
    # a cost that weighs x or y integrates them
    sc = qc.Scenario.tilt(15, t_final=0.5)
    thesis = qc.evaluate_cost(MODEL, qc.PID(), sc).final_state[0]
    tracking = qc.evaluate_cost(MODEL, qc.PID(), sc, cost="tracking").final_state[0]
    ix = [MODEL.state_names.index(c) for c in ("x", "y")]
    assert np.isnan(thesis[ix]).all() and np.isfinite(tracking[ix]).all()
    cl = qc.closed_loop(MODEL, qc.PID(), sc)
    with pytest.raises(ValueError, match="build the loop with this cost"):
        cl.scenario_vector(sc, Cost.tracking())
