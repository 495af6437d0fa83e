"""Monte-Carlo campaigns (quadctl.campaigns.monte_carlo).

Oracles: the characteristics computed inside the compiled loop against
:func:`quadctl.stepinfo` of the stored trajectories of the same runs
(:func:`quadctl.simulate_batch`), known answers (a law stable everywhere in
the sample: 100 %; a destabilizing gain: 0 %), the Wilson interval's closed
form, and invariances (same seed, any workers or chunking: the same bits).
"""

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import quadctl as qc
from quadctl.campaigns import METRICS, MonteCarloResult, Normal, Uniform, montecarlo
from quadctl.campaigns import wilson_interval

MODEL = qc.QuadrotorModel()
PID = qc.PID.preset("apso")
SHORT = qc.Scenario.tilt(15, t_final=2.0)


def _same(a, b):
    """Equal bit for bit (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _results_equal(r1: MonteCarloResult, r2: MonteCarloResult):
    for f in ("cost", "diverged", "t_diverged", "success", "peak_rotor_speed",
              "saturated_fraction", "final_state"):
        assert _same(getattr(r1, f), getattr(r2, f)), f
    for c in r1.metrics:
        for m in r1.metrics[c]:
            assert _same(r1.metrics[c][m], r2.metrics[c][m]), (c, m)
    for k in r1.samples:
        assert _same(r1.samples[k], r2.samples[k]), k


@pytest.fixture(scope="module")
def campaign():
    return montecarlo(MODEL, PID, SHORT, n=12, rng=3,
                      params={"mass": Uniform(0.55, 0.65), "Ixx": Normal(0, 0.05, relative=True)},
                      x0={"roll": Uniform(-0.4, 0.4), "dz": Normal(0.0, 0.2)}, workers=1)


def test_metrics_equal_stepinfo_of_the_stored_runs(campaign):
    mc = campaign
    s = mc.samples
    params = [MODEL.params.replace(mass=s["mass"][b], Ixx=s["Ixx"][b]) for b in range(mc.n)]
    X0 = np.tile(SHORT.initial_state(), (mc.n, 1))
    X0[:, 0], X0[:, 7] = s["x0.phi"], s["x0.dz"]
    runs = qc.simulate_batch(MODEL, PID, SHORT, params=params, x0=X0, workers=1)
    for b, r in enumerate(runs):
        info = r.stepinfo()
        assert mc.cost[b] == pytest.approx(r.cost, rel=1e-12)
        assert mc.diverged[b] == r.diverged
        assert mc.peak_rotor_speed[b] == pytest.approx(r.omega.max(), rel=1e-12)
        for c in mc.channels:
            for m in METRICS:
                want = info[c][m]
                got = mc.metrics[c][m][b]
                if math.isnan(want):
                    assert math.isnan(got), (b, c, m)
                else:
                    assert got == pytest.approx(want, rel=1e-9, abs=1e-12), (b, c, m)


def test_samples_follow_their_specs(campaign):
    mc = campaign
    assert set(mc.samples) == {"mass", "Ixx", "x0.phi", "x0.dz"}
    assert np.all((mc.samples["mass"] >= 0.55) & (mc.samples["mass"] < 0.65))
    assert np.all(np.abs(mc.samples["x0.phi"]) <= 0.4)
    big = montecarlo(MODEL, PID, qc.Scenario.tilt(15, t_final=0.01), n=4000, rng=0,
                     params={"Ixx": Normal(0.0, 0.05, relative=True)}, metrics=(), rotor=False)
    # (5 % so that no draw reaches Ixx < Izz - Iyy, 27 % down: no rigid body)
    ixx = big.samples["Ixx"]
    nominal = MODEL.params.Ixx
    assert ixx.mean() == pytest.approx(nominal, rel=0.01)
    assert ixx.std() == pytest.approx(0.05 * nominal, rel=0.05)


def test_a_law_stable_over_the_whole_sample_reports_100_percent(campaign):
    assert campaign.success.all() and campaign.success_rate == 1.0
    lo, hi = campaign.confidence_interval()
    assert hi == 1.0 and 0.0 < lo < 1.0
    # n = 12 successes of 12: the Wilson lower bound n / (n + z^2)
    z = 1.959963984540054
    assert lo == pytest.approx(12 / (12 + z * z), rel=1e-9)


def test_a_destabilizing_gain_reports_0_percent():
    mc = montecarlo(MODEL, PID, SHORT, n=6, rng=0, gains={"roll_kp": -PID.gains.roll_kp},
                    params={"mass": Uniform(0.55, 0.65)}, workers=1)
    assert mc.success_rate == 0.0 and mc.diverged.all()
    assert np.all(np.isinf(mc.cost)) and np.all(mc.t_diverged > 0)
    assert all(np.isnan(v).all() for v in mc.metrics["phi"].values())
    plant0 = MODEL.params.replace(mass=float(mc.samples["mass"][0]))
    r = qc.simulate(MODEL, PID, SHORT.replace(params=plant0),
                    gains={"roll_kp": -PID.gains.roll_kp})
    assert r.diverged and mc.t_diverged[0] == pytest.approx(r.t_diverged)
    assert mc.confidence_interval()[0] == 0.0


def test_the_same_seed_gives_the_same_campaign_on_any_workers():
    kw = dict(n=10, params={"mass": Uniform(0.55, 0.65)}, x0={"pitch": Uniform(-0.3, 0.3)})
    base = montecarlo(MODEL, PID, SHORT, rng=7, workers=1, **kw)
    _results_equal(base, montecarlo(MODEL, PID, SHORT, rng=7, workers=2, **kw))
    _results_equal(base, montecarlo(MODEL, PID, SHORT, rng=np.random.default_rng(7),
                                    workers=2, chunk_size=3, **kw))
    _results_equal(base, montecarlo(MODEL, PID, SHORT, rng=7, workers=map, chunk_size=4, **kw))
    with ThreadPoolExecutor(2) as ex:
        _results_equal(base, montecarlo(MODEL, PID, SHORT, rng=7, workers=ex, chunk_size=2,
                                        **kw))
    other = montecarlo(MODEL, PID, SHORT, rng=8, workers=1, **kw)
    assert not _same(base.cost, other.cost)


def test_sampled_disturbances_match_a_simulation_with_those_pulses():
    sc = qc.Scenario.tilt(15, t_final=3.0,
                          disturbances=[qc.Disturbance("fz", -0.6, start=1.0, duration=0.2)])
    mc = montecarlo(MODEL, PID, sc, n=3, rng=2, workers=1,
                    disturbances={"start": Uniform(0.5, 2.0), "fz.magnitude": Uniform(-1, 0)})
    assert set(mc.samples) == {"fz.start", "fz.magnitude"}
    for b in range(3):
        d = qc.Disturbance("fz", mc.samples["fz.magnitude"][b], start=mc.samples["fz.start"][b],
                           duration=0.2)
        r = qc.simulate(MODEL, PID, sc.replace(disturbances=(d,)))
        assert mc.cost[b] == pytest.approx(r.cost, rel=1e-12)
        assert mc.metrics["z"]["Peak"][b] == pytest.approx(r.stepinfo("z").Peak, rel=1e-9)


def test_rotor_limits_show_in_peak_speed_and_saturation():
    limited = qc.QuadrotorParams(omega_max=320.0)
    sc = qc.Scenario.tilt(40, t_final=2.0, params=limited)
    mc = montecarlo(MODEL, qc.SlidingMode(), sc, n=2, rng=0, params={"mass": [0.6, 0.65]},
                    workers=1)
    for b, m in enumerate((0.6, 0.65)):
        r = qc.simulate(MODEL, qc.SlidingMode(), sc, params=limited.replace(mass=m))
        assert mc.peak_rotor_speed[b] == pytest.approx(r.omega.max(), rel=1e-12)
        assert mc.saturated_fraction[b] == pytest.approx(r.saturation_fraction, rel=1e-12)
    assert np.all(mc.peak_rotor_speed <= 320.0 + 1e-9)


def test_fewer_metrics_and_no_rotor_give_the_same_numbers(campaign):
    mc = montecarlo(MODEL, PID, SHORT, n=12, rng=3,
                    params={"mass": Uniform(0.55, 0.65), "Ixx": Normal(0, 0.05, relative=True)},
                    x0={"roll": Uniform(-0.4, 0.4), "dz": Normal(0.0, 0.2)}, workers=2,
                    metrics=("SettlingTime", "Overshoot"), rotor=False)
    assert np.isnan(mc.peak_rotor_speed).all()
    assert set(mc.metrics["phi"]) == {"SettlingTime", "Overshoot"}
    np.testing.assert_allclose(mc.cost, campaign.cost, rtol=1e-12)
    for c in mc.channels:
        for m in ("SettlingTime", "Overshoot"):
            np.testing.assert_allclose(mc.metrics[c][m], campaign.metrics[c][m], rtol=1e-9,
                                       atol=1e-12)
    np.testing.assert_array_equal(mc.success, campaign.success)


def test_statistics_tables_and_figures(campaign):
    mc = campaign
    p = mc.percentiles("SettlingTime", "roll", q=(0, 50, 100))
    v = mc.metric("SettlingTime", "phi")
    assert p[0] == v.min() and p[2] == v.max()
    tab = mc.summary()
    assert tab.header[:4] == ("quantity", "unit", "finite", "mean")
    assert "success 100.0 %" in tab.title
    assert any(r[0] == "roll SettlingTime" for r in tab.rows)
    fig = mc.hist("Overshoot", "pitch")
    assert len(fig.axes) == 1
    fig = mc.envelope(n=3, channels=["roll", "altitude"])
    assert len(fig.axes) == 2
    assert "12 samples" in repr(mc)
    with pytest.raises(ValueError, match="needs a channel"):
        mc.metric("SettlingTime")


def test_wilson_interval_closed_forms():
    z = 1.959963984540054
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(z * z / (10 + z * z), rel=1e-12)
    lo, hi = wilson_interval(5, 10)
    assert (lo + hi) / 2 == pytest.approx(0.5) and lo == pytest.approx(1 - hi)
    with pytest.raises(ValueError, match="level"):
        wilson_interval(1, 2, level=1.5)


@pytest.mark.parametrize("kw, exc, match", [
    (dict(params={"mas": Uniform(0.5, 0.6)}), ValueError, "unknown parameter 'mas'"),
    (dict(params={"mass": Uniform(-0.2, -0.1)}), ValueError, "mass"),
    (dict(x0={"phi": Uniform(1.58, 1.7)}), ValueError, "90 deg"),
    (dict(x0={"spin": 1.0}), ValueError, "unknown state 'spin'"),
    (dict(disturbances={"start": 1.0}), ValueError, "no field"),
    (dict(params={"mass": "heavy"}), TypeError, "params\\['mass'\\]"),
    (dict(workers=0), ValueError, "workers"),
    (dict(rng="seed"), TypeError, "rng"),
    (dict(metrics=("Wobble",)), ValueError, "Wobble"),
    (dict(n=0), ValueError, "n must be"),
])
def test_bad_arguments_name_the_field(kw, exc, match):
    kw = {"n": 2, **kw}
    with pytest.raises(exc, match=match):
        montecarlo(MODEL, PID, SHORT, **kw)


def test_specs_validate_their_fields():
    with pytest.raises(ValueError, match="Uniform.high"):
        Uniform(1.0, 1.0)
    with pytest.raises(ValueError, match="Normal.std"):
        Normal(0.0, -1.0)
    with pytest.raises(TypeError, match="Uniform.low"):
        Uniform("a", 1.0)


def test_samples_as_scenarios_rerun_the_same_runs():
    sc = qc.Scenario.tilt(15, t_final=2.0,
                          disturbances=[qc.Disturbance("roll", 0.01, start=0.5, duration=0.2)])
    mc = montecarlo(MODEL, PID, sc, n=3, rng=4, workers=1, params={"mass": Uniform(0.55, 0.65)},
                    x0={"pitch": Uniform(-0.2, 0.2)}, disturbances={"start": Uniform(0.2, 1.0)})
    scs = mc.scenarios()
    assert len(scs) == 3 and len(mc.scenarios(2)) == 2
    for b, s in enumerate(scs):
        r = qc.simulate(MODEL, PID, s)
        assert r.cost == pytest.approx(mc.cost[b], rel=1e-12)
        assert s.params.mass == mc.samples["mass"][b]
    with pytest.raises(ValueError, match="n must be"):
        mc.scenarios(4)


def test_robust_objective_reduces_the_per_sample_costs_of_each_candidate():
    from quadctl.campaigns import robust_objective, robust_tune

    sample = montecarlo(MODEL, PID, qc.Scenario.tilt(15, t_final=1.0), n=3, rng=5, workers=1,
                        params={"mass": Uniform(0.55, 0.65)}, metrics=(), rotor=False)
    space = {"altitude_kp": (50.0, 150.0), "altitude_kd": (20.0, 60.0)}
    X = np.array([[97.8, 42.3], [140.0, 25.0]])
    want = np.array([[qc.simulate(MODEL, PID, s, gains={"altitude_kp": a, "altitude_kd": d}).cost
                      for s in sample.scenarios()] for a, d in X])
    for objective, reduce in (("mean", np.mean), ("max", np.max),
                              (50.0, lambda c, axis: np.percentile(c, 50.0, axis=axis))):
        f = robust_objective(sample, space, objective=objective, workers=2)
        np.testing.assert_allclose(f(X), reduce(want, axis=1), rtol=1e-12)
    tuned = robust_tune(sample, space, objective="max", popsize=6, maxiter=3, rng=0, workers=1)
    assert tuned.value == pytest.approx(tuned.result.fun, rel=1e-12)
    assert 50.0 <= tuned.gains.altitude_kp <= 150.0
    assert tuned.value == pytest.approx(max(
        qc.simulate(MODEL, PID, s, gains=tuned.gains).cost for s in sample.scenarios()),
        rel=1e-12)
    with pytest.raises(ValueError, match="objective"):
        robust_objective(sample, space, objective="median")


def test_an_interrupted_robust_tuning_says_so():
    """Ctrl-C (a callback raising KeyboardInterrupt) at the second iteration: the best
    gains so far, flagged in the result and its repr, with a warning."""
    from quadctl.campaigns import robust_tune

    sample = montecarlo(MODEL, PID, qc.Scenario.tilt(15, t_final=0.5), n=3, rng=0, workers=1,
                        params={"mass": Uniform(0.55, 0.65)}, metrics=(), rotor=False)
    calls = {"n": 0}

    def stop(intermediate_result):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    with pytest.warns(RuntimeWarning, match="interrupted"):
        t = robust_tune(sample, {"altitude_kp": (50, 150)}, popsize=4, maxiter=50, rng=0,
                        workers=1, callback=stop)
    assert t.interrupted and t.feasible and "INTERRUPTED" in repr(t)
    assert t.result.nit < 50


def _half_map(fn, items):
    items = list(items)
    return list(map(fn, items[: len(items) // 2]))


def _reversed_map(fn, items):
    return list(map(fn, list(items)))[::-1]


def test_a_map_that_drops_chunks_is_refused():
    """workers= a map returning fewer results than chunks: an error naming the count, not
    a result whose arrays are shorter than its sample count."""
    with pytest.raises(RuntimeError, match="returned 1 results for 2 tasks"):
        montecarlo(MODEL, PID, qc.Scenario.tilt(15, t_final=0.2), n=8, rng=0, chunk_size=4,
                   workers=_half_map, params={"mass": Uniform(0.55, 0.65)})


def test_a_map_that_reorders_chunks_gives_each_sample_its_own_cost():
    kw = dict(n=8, rng=0, chunk_size=2, params={"mass": Uniform(0.55, 0.65)})
    sc = qc.Scenario.tilt(15, t_final=0.5)
    base = montecarlo(MODEL, PID, sc, workers=1, **kw)
    shuffled = montecarlo(MODEL, PID, sc, workers=_reversed_map, **kw)
    np.testing.assert_array_equal(shuffled.cost, base.cost)
    np.testing.assert_array_equal(shuffled.samples["mass"], base.samples["mass"])


def test_every_drawn_airframe_passes_the_checks_across_fields():
    """omega_min drawn above omega_max in some samples: refused before any run, naming a
    sample and its draws, as QuadrotorParams refuses the combination."""
    limits = MODEL.params.omega_max
    with pytest.raises(ValueError, match=r"sample \d+ \(omega_min=.*omega_max"):
        montecarlo(MODEL, PID, SHORT, n=20, rng=0, workers=1,
                   params={"omega_min": Uniform(0.5 * limits, 1.5 * limits)})


def test_independent_inertia_draws_that_break_the_triangle_inequality_are_refused():
    """Ixx, Iyy -10 % and Izz +10 % drawn one by one: 1.43e-2 > 1.35e-2, no rigid body."""
    with pytest.raises(ValueError, match=r"sample \d+ .*triangle inequality"):
        montecarlo(MODEL, PID, SHORT, n=400, rng=0, workers=1,
                   params={k: Uniform(-0.1, 0.1, relative=True) for k in ("Ixx", "Iyy", "Izz")})


def test_the_inertia_key_draws_rigid_bodies():
    """J = tr(S) I - S with the mass's second moment S scaled along each axis: the
    closed form for a diagonal tensor (S_x = (Iyy + Izz - Ixx) / 2, ...), every sample
    within the triangle inequality, and the draws' order fixed by the seed."""
    from quadctl.campaigns.monte_carlo import _inertia_draws

    base = MODEL.params
    rng = np.random.default_rng(5)
    out = _inertia_draws(Uniform(-0.3, 0.3, relative=True), rng, 2000, base)
    f = np.random.default_rng(5).uniform(-0.3, 0.3, (3, 2000)) + 1.0
    Sx = (base.Iyy + base.Izz - base.Ixx) / 2
    Sy = (base.Ixx + base.Izz - base.Iyy) / 2
    Sz = (base.Ixx + base.Iyy - base.Izz) / 2
    np.testing.assert_allclose(out["Ixx"], f[1] * Sy + f[2] * Sz, rtol=1e-14)
    np.testing.assert_allclose(out["Iyy"], f[0] * Sx + f[2] * Sz, rtol=1e-14)
    np.testing.assert_allclose(out["Izz"], f[0] * Sx + f[1] * Sy, rtol=1e-14)
    assert set(out) == {"Ixx", "Iyy", "Izz"}        # no products for a diagonal tensor
    assert np.all(out["Izz"] <= out["Ixx"] + out["Iyy"])
    # with products of inertia: every sample positive definite and within the bound
    tilted = base.replace(Ixy=1.0e-3, Ixz=-5.0e-4)
    out = _inertia_draws(Normal(0.0, 0.2, relative=True), np.random.default_rng(1), 500, tilted)
    for b in range(500):
        J = tilted.replace(**{k: float(v[b]) for k, v in out.items()})
        eig = np.linalg.eigvalsh(J.inertia)
        assert eig[0] > 0 and eig[2] <= eig[0] + eig[1] * (1 + 1e-12)
    mc = montecarlo(MODEL, PID, SHORT, n=4, rng=2, workers=1, metrics=(), rotor=False,
                    params={"mass": Uniform(0.55, 0.65), "inertia": Uniform(-0.1, 0.1,
                                                                             relative=True)})
    assert {"mass", "Ixx", "Iyy", "Izz"} <= set(mc.samples)
    with pytest.raises(ValueError, match="'inertia' draws the whole inertia tensor"):
        montecarlo(MODEL, PID, SHORT, n=4, rng=2, workers=1,
                   params={"inertia": Uniform(-0.1, 0.1, relative=True), "Izz": 0.01})
    with pytest.raises(ValueError, match="must be > 0"):
        montecarlo(MODEL, PID, SHORT, n=50, rng=2, workers=1,
                   params={"inertia": Normal(0.0, 2.0, relative=True)})


def test_two_laws_with_the_same_printed_label_are_refused():
    from quadctl.campaigns import region_of_attraction

    with pytest.raises(ValueError, match="both '1'"):
        region_of_attraction({1: PID, "1": PID}, roll=[0.0], pitch=[0.0])


@pytest.mark.parametrize("kw, match", [({"samples_per_second": 0}, "samples_per_second"),
                                       ({"samples_per_second": 2.5}, "samples_per_second"),
                                       ({"tilt_max": 0.0}, "tilt_max"),
                                       ({"tilt_max": 2.0}, "tilt_max")])
def test_feasibility_checks_its_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        qc.figure_eight().feasibility(**kw)


def test_a_campaign_says_which_channel_failed_and_by_how_much():
    """Backstepping believes 650 g: a lighter or heavier plant settles off 4 m.  The
    result names the channel, the count and the median final error, which are the
    final states' own."""
    import quadctl as qc
    from quadctl.campaigns import Uniform, montecarlo
    from quadctl.thesis.scenarios import study_scenario, thesis_model

    mc = montecarlo(thesis_model(actuation="voltage"), qc.Backstepping(),
                    study_scenario(15, t_final=10.0), 3, params={"mass": Uniform(0.55, 0.62)},
                    rng=0, metrics=(), rotor=False, backend="vm")
    zi = thesis_model().state_names.index("z")
    err = np.abs(mc.final_state[:, zi] - 4.0)
    off = ~mc.diverged & (err > 0.02)
    count, median, band = mc.failures["z"]
    assert count == int(off.sum()) > 0 and median == pytest.approx(np.median(err[off]))
    assert band == pytest.approx(0.02)
    assert f"off the band: z {count}" in repr(mc)
    assert "ended off the band: z" in mc.summary().caption
    ok = montecarlo(qc.QuadrotorModel(), qc.PID.preset("apso"), qc.Scenario.tilt(15, t_final=6.0),
                    2, params={"mass": Uniform(0.64, 0.66)}, rng=0, metrics=(), rotor=False,
                    backend="vm")
    assert ok.success_rate == 1.0 and "off the band" not in repr(ok)
