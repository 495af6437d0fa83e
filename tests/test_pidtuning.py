"""Spec-driven PID tuning: the specs are checked independently of pidtune's code
(python-control's margins of C G rebuilt from the gains and the parameters, the
nonlinear run re-simulated, RK4's stability polynomial on python-control's poles)."""

import math
import warnings

import control
import numpy as np
import pytest

import quadctl as qc
from quadctl.pidtuning import pidtune

MODEL = qc.QuadrotorModel()
P = MODEL.params
BUDGET = dict(popsize=12, maxiter=10, rng=0)


def roll_loop(g):
    """L = C G for the roll loop from first principles: C = kp + ki/s + kd s of the
    default PID, whose output is the commanded acceleration (U2 = (Ixx / l) v), and at
    hover phi'' = (l / Ixx) U2 = v."""
    C = control.tf([g.roll_kd, g.roll_kp, g.roll_ki], [1.0, 0.0])
    G = control.tf([1.0], [1.0, 0.0, 0.0])
    return C * G


def rk4_ok(res, scenario, safety=0.9):
    cl = qc.closed_loop(MODEL, res.pid)
    ref = {c: v[0] for c, v in scenario.reference_values().items()}
    for z in cl.linearize(ref).poles() * scenario.dt:
        if z.real < 0:
            amp = abs(1 + z / safety + (z / safety) ** 2 / 2 + (z / safety) ** 3 / 6
                      + (z / safety) ** 4 / 24)
            if amp > 1 + 1e-12:
                return False
        elif abs(z) > safety * 2 * math.sqrt(2):
            return False
    return True


@pytest.fixture(scope="module")
def roll60():
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # met: no warning
        return pidtune(MODEL, "roll", phase_margin=60, overshoot=5, **BUDGET)


def test_roll_loop_meets_60_degrees_and_5_percent(roll60):
    res = roll60
    assert res.met and "all specs met" in repr(res)
    gm, pm, wcg, wcp = control.margin(roll_loop(res.gains))
    assert pm >= 60.0
    assert all(p.real < 0 for p in control.feedback(roll_loop(res.gains), 1).poles())
    spec = {s.spec: s for s in res.specs}
    assert spec["phase_margin"].achieved == pytest.approx(pm, rel=1e-6)
    # overshoot on the nonlinear model, simulated again here
    again = qc.simulate(MODEL, res.pid, res.scenario)
    os_ = again.stepinfo("phi").Overshoot
    assert os_ < 5.0 and spec["overshoot"].achieved == pytest.approx(os_, rel=1e-9)
    tab = res.table()
    assert [r[-1] for r in tab.rows] == ["met", "met"]
    # only the roll gains were tuned
    assert res.gains.pitch_kp == qc.PIDGains().pitch_kp
    assert rk4_ok(res, res.scenario)
    assert res.loop_report is not None


def test_crossover_spec_against_python_control():
    res = pidtune(MODEL, "roll", crossover=20.0, phase_margin=45, **BUDGET)
    gm, pm, wcg, wcp = control.margin(roll_loop(res.gains))
    spec = {s.spec: s for s in res.specs}
    assert spec["crossover"].achieved == pytest.approx(wcp, rel=1e-6)
    assert res.met and abs(wcp / 20.0 - 1) <= 0.1 and pm >= 45


def test_impossible_spec_is_reported_missed_with_the_closest_value():
    with pytest.warns(RuntimeWarning, match=r"settling_time <= 0.01 s: MISSED"):
        res = pidtune(MODEL, "roll", phase_margin=60, settling_time=0.01, **BUDGET)
    assert not res.met
    (miss,) = res.missed
    ts = qc.simulate(MODEL, res.pid, res.scenario).stepinfo("phi").SettlingTime
    assert miss.spec == "settling_time" and miss.achieved == pytest.approx(ts, rel=1e-9)
    assert miss.miss == pytest.approx(ts - 0.01, rel=1e-9)
    row = [r for r in res.table().rows if r[1] == "settling_time"][0]
    assert row[-1].startswith("MISSED by") and "MISSED" in repr(res)
    assert rk4_ok(res, res.scenario)


def test_rotor_limit_as_thrust_to_weight():
    res = pidtune(MODEL, "roll", overshoot=5, thrust_to_weight=1.5, **BUDGET)
    (om,) = [s for s in res.specs if s.spec == "omega_max"]
    assert om.target == pytest.approx(math.sqrt(1.5 * P.mass * P.g / (4 * P.Kf)))
    r = qc.simulate(MODEL, res.pid, res.scenario)
    peak = max(float(np.max(r[f"Omega{i}_actual"])) for i in range(1, 5))
    assert om.achieved == pytest.approx(peak, rel=1e-9) and om.met == (peak <= om.target)


def test_bad_arguments():
    with pytest.raises(ValueError, match="at least one spec"):
        pidtune(MODEL, "roll")
    with pytest.raises(ValueError, match="not both"):
        pidtune(MODEL, "roll", omega_max=300, thrust_to_weight=2)
    with pytest.raises(ValueError, match="channels"):
        pidtune(MODEL, "rol", overshoot=5)
    with pytest.raises(ValueError, match="phase_margin"):
        pidtune(MODEL, "roll", phase_margin=-3)
    with pytest.raises(ValueError, match="bounds"):
        pidtune(MODEL, "roll", overshoot=5, bounds={"kx": (1, 2)})
    with pytest.raises(TypeError, match="model"):
        pidtune("quad", "roll", overshoot=5)


def test_an_interrupted_pidtune_says_so():
    """Ctrl-C at the third iteration: the best gains so far, flagged in the result, its
    repr and table, with a warning; never "all specs met"."""
    calls = {"n": 0}

    def stop_at_3(intermediate_result):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt

    with pytest.warns(RuntimeWarning, match="interrupted"):
        res = pidtune(MODEL, "roll", phase_margin=60, overshoot=5, popsize=6, maxiter=200,
                      rng=0, callback=stop_at_3)
    assert res.interrupted and not res.met
    assert "INTERRUPTED" in repr(res) and "INTERRUPTED" in res.table().caption
    assert res.optimizer_result.nit < 200


def test_a_pidtune_whose_every_candidate_is_rejected_is_not_a_result():
    """Derivative gains from 1e4 to 1e5: every recovery diverges, no candidate is
    acceptable; the result says so and meets nothing, whatever its margins."""
    with pytest.warns(RuntimeWarning, match="no feasible candidate"):
        res = pidtune(MODEL, "roll", phase_margin=60, bounds={"kd": (1e4, 1e5)}, popsize=4,
                      maxiter=2, rng=0)
    assert not res.feasible and not res.met
    assert "no feasible candidate" in repr(res)


def test_an_overshoot_spec_on_a_channel_that_never_moves_is_not_met():
    """The recovery starts the yaw at its reference: stepinfo's overshoot is NaN (no
    change to measure), which is not 0 % and meets no spec."""
    sc = qc.Scenario(x0={"phi": 0.26, "z": 3.0}, references={"roll": 0.0, "yaw": 0.0},
                     t_final=1.0)
    with pytest.warns(RuntimeWarning):
        res = pidtune(MODEL, "yaw", overshoot=5, scenario=sc, popsize=4, maxiter=1, rng=0)
    spec = next(s for s in res.specs if s.spec == "overshoot")
    assert math.isnan(spec.achieved) and not spec.met and not res.met
    assert "never moved" in spec.describe()
