"""The generic tuning interface."""

import numpy as np
import pytest

import quadctl as qc
from quadctl.thesis import PID_SPACE

MODEL = qc.QuadrotorModel(ideal_actuators=True)
SC = qc.Scenario.tilt(15, t_final=10.0)


@pytest.mark.slow
def test_apso_beats_table_5_5_apso_gains_on_eq_5_1():
    """Tuning the four loops with APSO (no seeding with the thesis's gains) gives an
    eq 5.1 cost no worse than Table 5.5's APSO gains on the same scenario."""
    thesis = qc.evaluate_cost(MODEL, qc.PID(), SC, gains=qc.PIDGains.preset("apso")).cost[0]
    res = qc.tune(qc.PID(), PID_SPACE, SC, cost="thesis", method="apso", model=MODEL,
                  popsize=30, maxiter=60, rng=0)
    assert np.isfinite(res.cost) and res.cost <= thesis
    # the reported cost is the cost of the returned gains
    again = qc.evaluate_cost(MODEL, qc.PID(), SC, gains=res.gains).cost[0]
    assert again == pytest.approx(res.cost, rel=1e-12)


def test_small_tuning_improves_and_is_reproducible():
    space = {"roll_kp": (1, 100), "roll_kd": (1, 50, "log")}
    sc = qc.Scenario.tilt(15, t_final=3.0)
    a = qc.tune(qc.PID(), space, sc, method="apso", model=MODEL, popsize=8, maxiter=6, rng=3)
    b = qc.tune(qc.PID(), space, sc, method="apso", model=MODEL, popsize=8, maxiter=6, rng=3)
    assert a.cost == b.cost and a.gains == b.gains
    np.testing.assert_array_equal(a.history.best, b.history.best)
    assert np.all(np.diff(a.history.best) <= 0)  # gbest never gets worse
    # fixed gains keep their value, tuned ones stay in bounds
    assert a.gains.pitch_kp == qc.PIDGains().pitch_kp
    assert 1 <= a.gains.roll_kp <= 100 and 1 <= a.gains.roll_kd <= 50
    assert a.n_simulations == 8 * 7
    assert set(a.stepinfo) == {"phi", "theta", "psi", "z"}
    assert "apso" in repr(a) and "roll_kd" in a.table().to_markdown()
    tab = a.table()
    assert isinstance(tab, qc.Table) and tab.header == ("gain", "value", "bounds")
    assert [r[:2] for r in tab.rows] == [(n, getattr(a.gains, n)) for n in space]
    assert tab.rows[1][2].endswith("log")


@pytest.mark.parametrize("method", ["pso", "de"])
def test_other_methods_through_same_interface(method):
    space = {"altitude_kp": (1, 100), "altitude_kd": (1, 60)}
    sc = qc.Scenario.tilt(15, t_final=3.0)
    start = qc.evaluate_cost(MODEL, qc.PID(), sc).cost[0]
    res = qc.tune(qc.PID(), space, sc, method=method, model=MODEL, popsize=8, maxiter=5, rng=0)
    assert res.method == method and np.isfinite(res.cost)
    assert res.cost <= qc.evaluate_cost(MODEL, qc.PID(), sc, gains=res.gains).cost[0] + 1e-15
    assert start > 0


def test_custom_optimizer_callable():
    calls = {}

    def random_search(func, bounds, *, popsize, maxiter, rng, callback, vectorized, **kw):
        gen = np.random.default_rng(rng)
        lo, hi = np.array(bounds).T
        X = gen.uniform(lo, hi, size=(popsize * maxiter, len(lo)))
        f = func(X)
        calls["n"] = len(X)
        i = int(np.argmin(f))
        return qc.OptimizeResult(x=X[i], fun=f[i], nit=maxiter, nfev=len(X), success=True,
                                 message="random search")

    res = qc.tune(qc.PID(), {"yaw_kp": (0.1, 50)}, qc.Scenario.tilt(15, t_final=2.0),
                  method=random_search, model=MODEL, popsize=5, maxiter=2, rng=0)
    assert calls["n"] == 10 and res.method == "random_search"


def test_robust_tuning_over_masses():
    p = qc.QuadrotorParams()
    scs = [qc.Scenario.tilt(15, t_final=2.0, params=p.replace(mass=m)) for m in (0.65, 0.55)]
    res = qc.tune(qc.PID(), {"altitude_kp": (1, 100)}, scs, method="pso", model=MODEL,
                  popsize=6, maxiter=3, rng=0)
    total = sum(qc.evaluate_cost(MODEL, qc.PID(), s, gains=res.gains).cost[0] for s in scs)
    assert res.cost == pytest.approx(total, rel=1e-12)
    assert res.n_simulations == 2 * 6 * 4


def test_callback_can_stop():
    seen = []

    def cb(intermediate_result):
        seen.append(intermediate_result.nit)
        if intermediate_result.nit >= 2:
            raise StopIteration

    res = qc.tune(qc.PID(), {"roll_kp": (1, 100)}, qc.Scenario.tilt(15, t_final=1.0),
                  method="pso", model=MODEL, popsize=4, maxiter=50, rng=0, callback=cb)
    assert max(seen) == 2 and not res.success


def test_diverging_candidates_cost_inf_not_nan():
    # negative gains are allowed by the space but destabilize: they must rank last
    res = qc.tune(qc.PID(), {"roll_kp": (-100, 100)}, qc.Scenario.tilt(15, t_final=2.0),
                  method="pso", model=MODEL, popsize=10, maxiter=3, rng=1)
    assert res.gains.roll_kp > 0 and np.isfinite(res.cost)


def test_bad_space_and_arguments():
    with pytest.raises(ValueError, match="unknown gains"):
        qc.tune(qc.PID(), {"roll_kx": (0, 1)})
    with pytest.raises(ValueError, match="low must be < high"):
        qc.tune(qc.PID(), {"roll_kp": (5, 1)})
    with pytest.raises(ValueError, match="finite"):
        qc.tune(qc.PID(), {"roll_kp": (0, np.inf)})
    with pytest.raises(ValueError, match="positive"):
        qc.tune(qc.PID(), {"roll_kp": (0, 1, "log")})
    with pytest.raises(ValueError, match="method"):
        qc.tune(qc.PID(), {"roll_kp": (0, 1)}, method="ga")
    with pytest.raises(ValueError, match="popsize"):
        qc.tune(qc.PID(), {"roll_kp": (0, 1)}, popsize=1)
    with pytest.raises(TypeError, match="controller"):
        qc.tune("pid", {"roll_kp": (0, 1)})
    with pytest.raises(TypeError, match="scenarios"):
        qc.tune(qc.PID(), {"roll_kp": (0, 1)}, scenarios=[1, 2])


def test_validation_reports_the_step_error():
    """The best gains are re-simulated at dt/4; the reported relative change is the
    RK4 error of the tuning step (here about 2e-6 at a coarse 40 ms step, ~1e-9 at
    1 ms), and a tolerance below it raises the warning."""
    sc = qc.Scenario.tilt(15, t_final=2.0, dt=0.04)
    gentle = qc.PID(qc.PIDGains(roll_kp=1.5, roll_ki=0.2, roll_kd=0.4, pitch_kp=1.5,
                                pitch_ki=0.2, pitch_kd=0.4, yaw_kp=0.05, yaw_ki=0.005,
                                yaw_kd=0.03, altitude_kp=3.0, altitude_ki=0.5,
                                altitude_kd=2.0))
    res = qc.tune(gentle, {"roll_kd": (0.5, 1.5)}, sc, method="pso", model=MODEL,
                  popsize=4, maxiter=1, rng=0)
    v = res.validation
    assert v["dt_fine"] == 0.01 and 1e-8 < v["rel_diff"] < 1e-4
    fine = qc.evaluate_cost(MODEL, gentle, sc.replace(dt=0.01), gains=res.gains).cost[0]
    assert v["cost_fine"] == pytest.approx(fine, rel=1e-9)
    with pytest.warns(RuntimeWarning, match="too coarse"):
        qc.tune(gentle, {"roll_kd": (0.5, 1.5)}, sc, method="pso", model=MODEL, popsize=4,
                maxiter=1, rng=0, validate=1e-9)
