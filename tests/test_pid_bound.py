"""The bound the report states on Table 5.2's pitch rise times (issue: "the bound on the two
Table 5.2 pitch entries shown next to the distance").

Oracle: the undamped oscillator.  On the acceleration-output reading the pitch loop with
no damping and no integral action is ``e'' = -Kp e``; released from rest at 15 degrees it
follows ``cos(sqrt(Kp) t)``, whose 10-90 % rise is ``(acos 0.1 - acos 0.9) / sqrt(Kp)``.
Damping only slows that first passage."""

import math

import pytest

from quadctl.thesis.published import CHANNEL_TABLES, GAIN_TABLES
from quadctl.thesis.study import RISE_FACTOR, undamped_rise


def test_rise_factor_is_the_oscillators():
    t1, t2 = math.acos(0.9), math.acos(0.1)      # cos(w t) = 0.9, then 0.1
    assert RISE_FACTOR == pytest.approx(t2 - t1, rel=1e-15)
    assert RISE_FACTOR == pytest.approx(1.0197, abs=1e-4)


@pytest.mark.parametrize("column, preset", [("Trial and error", "trial_and_error"),
                                            ("Standard PSO", "pso")])
def test_the_undamped_rise_is_the_oscillators_and_above_the_published(column, preset):
    kp = GAIN_TABLES["5.5"][column]["pitch"][0]
    rise = undamped_rise(preset)
    assert rise == pytest.approx(RISE_FACTOR / math.sqrt(kp), rel=5e-3)
    # the published rise is below the bound: no reading of the gains reaches it
    assert CHANNEL_TABLES["5.2"][2][column]["RiseTime"] < rise


def test_damping_only_slows_the_rise():
    from quadctl.controllers.pid import PID, PIDGains
    from quadctl.thesis.readings import REPRODUCTION
    from quadctl.thesis.scenarios import study_scenario, thesis_model
    from quadctl.simulation import simulate

    opts = REPRODUCTION["pid"].law_options()
    g = PIDGains.preset("trial_and_error")
    model, sc = thesis_model(ideal_actuators=True), study_scenario(15).replace(t_final=2.0)
    rises = [simulate(model, PID(g.replace(pitch_kd=kd, pitch_ki=0.0), **opts), sc)
             .stepinfo()["theta"].RiseTime for kd in (0.0, 1.0, 2.3, 4.0)]
    assert rises == sorted(rises) and rises[0] == pytest.approx(undamped_rise("trial_and_error"))
