"""Contract tests shared by every quadctl optimizer (pso, the apso variants,
DE wrapper).

Oracles are analytic: the known minima of the standard test functions, the
bounds, eq 4.5 evaluated by hand, an independent transcription of the
thesis's adaptive PSO (eqs 4.1-4.5), invariances (shifting the problem
shifts the result), and self-consistency (same seed -> same bits, for any
workers / vectorized setting).
"""

from __future__ import annotations

import dataclasses
import functools
import multiprocessing.pool
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

from quadctl.optimize.functions import ackley, rastrigin, rosenbrock, sphere
from quadctl.optimize import (OptimizeHistory, OptimizeResult, apso,
                              apso_inertia, differential_evolution,
                              plot_convergence, pso)

OPTIMIZERS = {
    "pso": pso,
    "apso": apso,  # the default variant, 'adaptive'
    "apso_thesis": functools.partial(apso, variant="thesis"),
    "apso_linear": functools.partial(apso, variant="linear"),
    "de": differential_evolution,
}
SWARMS = {k: v for k, v in OPTIMIZERS.items() if k != "de"}


@pytest.fixture(params=list(OPTIMIZERS), ids=list(OPTIMIZERS))
def opt(request):
    return OPTIMIZERS[request.param]


@pytest.fixture(params=list(SWARMS), ids=list(SWARMS))
def swarm(request):
    return SWARMS[request.param]


# --------------------------------------------------------------------------
# test functions (module level so a process pool can pickle them)
# --------------------------------------------------------------------------
def quartic_rows(X):
    """Cost built from +, -, * only, summed column by column, so a row gives
    bit-identical values whether evaluated alone or in a batch."""
    X = np.asarray(X, dtype=float)
    out = np.zeros(X.shape[0])
    for j in range(X.shape[1]):
        t = X[:, j] - 0.3 * (j + 1)
        out = out + (j + 1.0) * t * t + 0.1 * t * t * t * t
    return out


def quartic(x):
    return float(quartic_rows(np.asarray(x)[None, :])[0])


def nan_half(x):
    """NaN on the half-space x0 > 1, a sphere elsewhere."""
    return float("nan") if x[0] > 1.0 else float(np.sum(np.asarray(x) ** 2))


BOUNDS3 = [(-2.0, 1.0), (-1.0, 3.0), (0.5, 4.0)]  # optimum of quartic inside


def _scalar(vec):
    def f(x):
        return float(vec(np.asarray(x)[None, :])[0])
    return f


class Recorder:
    """Cost wrapper that records every point (and value) it is called on."""

    def __init__(self, f, vectorized=False):
        self.f, self.vectorized = f, vectorized
        self.points, self.values = [], []

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        v = self.f(x)
        if self.vectorized:
            self.points.extend(np.array(x, copy=True))
            self.values.extend(np.asarray(v, dtype=float))
        else:
            self.points.append(np.array(x, copy=True))
            self.values.append(float(v))
        return v


def assert_identical(a, b):
    """Bit-identical results, history and final population included."""
    assert np.array_equal(a.x, b.x)
    assert a.fun == b.fun
    assert (a.nit, a.nfev, a.status, a.message) == (b.nit, b.nfev, b.status,
                                                    b.message)
    for f in dataclasses.fields(OptimizeHistory):
        ha, hb = getattr(a.history, f.name), getattr(b.history, f.name)
        if ha is None:
            assert hb is None
        else:
            assert np.array_equal(ha, hb, equal_nan=True), f.name
    assert np.array_equal(a.population, b.population)
    assert np.array_equal(a.population_energies, b.population_energies)


# --------------------------------------------------------------------------
# convergence on the standard functions
# --------------------------------------------------------------------------
# (function, half-width of the box, ndim, popsize, maxiter, x*, f tol, x tol)
# Budgets chosen so that every optimizer passes for seeds 0..19 (0..9 for
# the two harder cases; checked when the suite was written); the test runs
# seed 0.  The whole file takes about 5 s, so nothing is marked slow.
CASES = {
    "sphere-2d": (sphere, 5.12, 2, 20, 50, 0.0, 1e-4, 1e-2),
    "sphere-5d": (sphere, 5.12, 5, 30, 100, 0.0, 1e-4, 1e-2),
    "sphere-10d": (sphere, 5.12, 10, 30, 200, 0.0, 1e-3, 5e-2),
    "rosenbrock-2d": (rosenbrock, 2.048, 2, 30, 200, 1.0, 1e-3, 1e-1),
    "rosenbrock-3d": (rosenbrock, 2.048, 3, 30, 400, 1.0, 1e-1, 5e-1),
    "rastrigin-2d": (rastrigin, 5.12, 2, 40, 100, 0.0, 1e-4, 1e-2),
    "ackley-2d": (ackley, 32.768, 2, 20, 100, 0.0, 1e-3, 1e-3),
    "ackley-5d": (ackley, 32.768, 5, 30, 200, 0.0, 1e-3, 1e-3),
    # harder, bigger budgets (still ~0.1-0.3 s each when vectorized)
    "rastrigin-5d": (rastrigin, 5.12, 5, 200, 500, 0.0, 1e-3, 1e-2),
    "ackley-10d": (ackley, 32.768, 10, 60, 500, 0.0, 1e-3, 1e-3),
}


@pytest.mark.parametrize("case", list(CASES))
def test_reaches_known_optimum(opt, case):
    f, b, d, n, it, xstar, ftol, xtol = CASES[case]
    res = opt(f, [(-b, b)] * d, popsize=n, maxiter=it, rng=0,
              vectorized=True)
    assert res.success, res.message
    assert res.fun < ftol
    assert np.max(np.abs(res.x - xstar)) < xtol
    # DE may stop early when its whole population has one cost (converged)
    assert res.nit <= it and res.nfev == n * (res.nit + 1)


def test_scalar_and_vectorized_agree_on_rastrigin(opt):
    """Non-vectorized path on a real test function (not bit-identity)."""
    res = opt(_scalar(rastrigin), [(-5.12, 5.12)] * 2, popsize=40,
              maxiter=100, rng=0)
    assert res.fun < 1e-4


# --------------------------------------------------------------------------
# bounds, reproducibility, callback, vectorized, workers
# --------------------------------------------------------------------------
def _pull_outside(x):
    # minimum at (5, -5, 5): outside the box, so particles hit the walls
    x = np.asarray(x)
    return float(np.sum((x - np.array([5.0, -5.0, 5.0])) ** 2))


def test_bounds_respected(opt):
    rec = Recorder(_pull_outside)
    res = opt(rec, BOUNDS3, popsize=12, maxiter=40, rng=3)
    P = np.array(rec.points)
    lo, hi = np.array(BOUNDS3).T
    assert P.shape == (res.nfev, 3)
    assert np.all(P >= lo) and np.all(P <= hi)
    assert np.all(res.population >= lo) and np.all(res.population <= hi)
    # the constrained optimum is the corner (1, -1, 4)
    np.testing.assert_allclose(res.x, [1.0, -1.0, 4.0], atol=1e-2)


@pytest.mark.parametrize("boundary", ["absorb", "reflect"])
def test_bounds_respected_vectorized_boundary_rules(swarm, boundary):
    rec = Recorder(lambda X: np.array([_pull_outside(x) for x in X]),
                   vectorized=True)
    res = swarm(rec, BOUNDS3, popsize=12, maxiter=40, rng=3,
                vectorized=True, boundary=boundary, vmax=np.inf)
    P = np.array(rec.points)
    lo, hi = np.array(BOUNDS3).T
    assert P.shape == (res.nfev, 3)
    assert np.all(P >= lo) and np.all(P <= hi)


def test_bounds_object_equals_pairs(opt):
    lo, hi = np.array(BOUNDS3).T
    a = opt(quartic, BOUNDS3, popsize=10, maxiter=15, rng=4)
    b = opt(quartic, scipy.optimize.Bounds(lo, hi), popsize=10, maxiter=15,
            rng=4)
    assert_identical(a, b)


def test_seed_reproducible(opt):
    a = opt(quartic, BOUNDS3, popsize=10, maxiter=25, rng=7)
    b = opt(quartic, BOUNDS3, popsize=10, maxiter=25, rng=7)
    c = opt(quartic, BOUNDS3, popsize=10, maxiter=25,
            rng=np.random.default_rng(7))
    assert_identical(a, b)
    assert_identical(a, c)
    d = opt(quartic, BOUNDS3, popsize=10, maxiter=25, rng=8)
    assert not np.array_equal(a.history.best, d.history.best)


def test_func_may_modify_its_argument(opt):
    def clobber(x):
        v = quartic(x)
        x[:] = 1e9  # must not leak into the optimizer's state
        return v

    def clobber_rows(X):
        v = quartic_rows(X)
        X[:] = 1e9
        return v

    a = opt(quartic, BOUNDS3, popsize=10, maxiter=10, rng=1)
    assert_identical(a, opt(clobber, BOUNDS3, popsize=10, maxiter=10, rng=1))
    assert_identical(a, opt(clobber_rows, BOUNDS3, popsize=10, maxiter=10,
                            rng=1, vectorized=True))


def test_no_global_random_state(opt):
    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    opt(quartic, BOUNDS3, popsize=10, maxiter=5, rng=1)
    assert np.array_equal(np.random.get_state()[1], before)


@pytest.mark.parametrize("stop_at", [1, 6])
def test_callback_stopiteration_stops_at_right_nit(opt, stop_at):
    seen = []

    def cb(intermediate_result):
        r = intermediate_result
        assert isinstance(r, scipy.optimize.OptimizeResult)
        seen.append((r.nit, r.fun, np.array(r.x)))
        if r.nit == stop_at:
            raise StopIteration

    res = opt(quartic, BOUNDS3, popsize=10, maxiter=50, rng=2, callback=cb)
    assert [s[0] for s in seen] == list(range(1, stop_at + 1))
    assert res.nit == stop_at
    assert not res.success and res.status == 2
    assert "callback" in res.message and "StopIteration" in res.message
    assert len(res.history) == stop_at + 1
    assert res.nfev == 10 * (stop_at + 1)
    assert res.fun == seen[-1][1] == res.history.best[-1]
    np.testing.assert_array_equal(res.x, seen[-1][2])


def test_callback_result_fields_track_history(opt):
    got = []
    res = opt(quartic, BOUNDS3, popsize=10, maxiter=8, rng=2,
              callback=lambda intermediate_result: got.append(
                  intermediate_result))
    assert [g.nit for g in got] == list(range(1, 9))
    np.testing.assert_array_equal([g.fun for g in got], res.history.best[1:])
    np.testing.assert_array_equal([g.nfev for g in got],
                                  res.history.nfev[1:])


def test_vectorized_equals_scalar(opt):
    a = opt(quartic, BOUNDS3, popsize=11, maxiter=30, rng=5)
    b = opt(quartic_rows, BOUNDS3, popsize=11, maxiter=30, rng=5,
            vectorized=True)
    assert_identical(a, b)


def test_workers_process_pool_equals_serial(opt):
    a = opt(quartic, BOUNDS3, popsize=11, maxiter=20, rng=6)
    b = opt(quartic, BOUNDS3, popsize=11, maxiter=20, rng=6, workers=2)
    assert_identical(a, b)


def test_workers_vectorized_blocks_equal_serial(opt):
    a = opt(quartic, BOUNDS3, popsize=11, maxiter=20, rng=6)
    b = opt(quartic_rows, BOUNDS3, popsize=11, maxiter=20, rng=6,
            vectorized=True, workers=2)
    assert_identical(a, b)


def test_workers_maplike_callables_equal_serial(opt):
    a = opt(quartic, BOUNDS3, popsize=11, maxiter=20, rng=6)
    with ThreadPoolExecutor(2) as ex:
        b = opt(quartic, BOUNDS3, popsize=11, maxiter=20, rng=6,
                workers=ex.map)

        def futures_map(f, xs):  # like dask's Client.map: returns futures
            return [ex.submit(f, x) for x in xs]

        c = opt(quartic, BOUNDS3, popsize=11, maxiter=20, rng=6,
                workers=futures_map)
    with multiprocessing.pool.ThreadPool(2) as pool:
        d = opt(quartic, BOUNDS3, popsize=11, maxiter=20, rng=6,
                workers=pool.map)
    for r in (b, c, d):
        assert_identical(a, r)


def test_unpicklable_func_with_process_pool(opt):
    with pytest.raises(TypeError, match="picklable"):
        opt(lambda x: 0.0, BOUNDS3, popsize=10, maxiter=2, workers=2)


# --------------------------------------------------------------------------
# result object and history
# --------------------------------------------------------------------------
def test_result_type_and_history(opt):
    res = opt(quartic, BOUNDS3, popsize=10, maxiter=12, rng=1)
    assert isinstance(res, OptimizeResult)
    assert isinstance(res, scipy.optimize.OptimizeResult)
    h = res.history
    assert isinstance(h, OptimizeHistory)
    assert len(h) == res.nit + 1 == 13
    assert res.nfev == 10 * 13
    assert np.all(np.diff(h.best) <= 0)
    assert h.best[-1] == res.fun == quartic(res.x)
    np.testing.assert_array_equal(h.nfev, 10 * np.arange(1, 14))
    assert np.all((h.diversity >= 0) & (h.diversity < 1))
    assert np.all(h.mean >= h.best)
    assert res.population.shape == (10, 3)
    assert res.population_energies.shape == (10,)
    with pytest.raises(dataclasses.FrozenInstanceError):
        h.best = None
    with pytest.raises(ValueError):
        h.best[0] = 1.0  # read-only array
    text = repr(res)
    assert "fun:" in text and "history:" in text and "success:" in text
    assert "<array shape=(10, 3)" in text  # big arrays summarised


def test_diversity_is_normalised_mean_distance_to_centroid(swarm):
    res = swarm(quartic, BOUNDS3, popsize=10, maxiter=3, rng=1)
    X = res.population
    lo, hi = np.array(BOUNDS3).T
    expected = np.mean(np.linalg.norm(X - X.mean(0), axis=1)) / np.linalg.norm(
        hi - lo)
    assert res.history.diversity[-1] == pytest.approx(expected, rel=1e-12)


def test_x0_seeds_first_particle(opt):
    x0 = np.array([0.3, 0.6, 0.9])  # the quartic's minimiser
    rec = Recorder(quartic)
    res = opt(rec, BOUNDS3, popsize=10, maxiter=3, rng=1, x0=x0)
    # scipy's DE round-trips the population through the unit cube: 1 ulp
    np.testing.assert_allclose(rec.points[0], x0, rtol=0, atol=1e-14)
    assert res.history.best[0] <= quartic(rec.points[0]) < 1e-12
    assert res.fun <= res.history.best[0]


def test_stagnation_stop(opt):
    ftol, patience = 1e-3, 4
    res = opt(quartic, BOUNDS3, popsize=10, maxiter=1000, rng=1, ftol=ftol,
              patience=patience)
    b = res.history.best
    assert res.success and res.status == 1
    assert res.nit < 1000 and "stagnation" in res.message
    k = res.nit
    assert b[k - patience] - b[k] <= ftol * abs(b[k - patience])
    assert all(b[j - patience] - b[j] > ftol * abs(b[j - patience])
               for j in range(patience, k))


def test_keyboard_interrupt_returns_best_so_far(opt):
    calls = {"n": 0}
    values = []

    def f(x):
        calls["n"] += 1
        if calls["n"] == 10 * 5 + 3:  # inside the 5th iteration's batch
            raise KeyboardInterrupt
        v = quartic(x)
        values.append(v)
        return v

    res = opt(f, BOUNDS3, popsize=10, maxiter=50, rng=1)
    assert not res.success and res.status == 3
    assert res.message == "interrupted"
    assert res.nit == 4
    assert res.fun == min(values[:50])  # best of the completed batches
    assert np.isfinite(res.x).all()


def test_progress_and_disp(opt, capsys):
    class Bar:
        instances = []

        def __init__(self, total, desc):
            self.total, self.desc, self.n, self.closed = total, desc, 0, False
            Bar.instances.append(self)

        def update(self, k):
            self.n += k

        def close(self):
            self.closed = True

    res = opt(quartic, BOUNDS3, popsize=10, maxiter=6, rng=1, progress=Bar,
              disp=True)
    bar = Bar.instances[-1]
    assert bar.total == 6 and bar.n == res.nit == 6 and bar.closed
    out = capsys.readouterr().out
    assert out.count("best f =") == 6


# --------------------------------------------------------------------------
# eq 4.5
# --------------------------------------------------------------------------
def test_apso_inertia_by_hand():
    # costs with f_gbest <= f_pbest <= f_current, gbest = 1
    w = apso_inertia(f_current=[4.0, 2.0, 1.0, 10.0],
                     f_pbest=[2.0, 2.0, 1.0, 1.0], f_gbest=1.0)
    # particle 0: a1 = 2/(2*4) = .25, a2 = 1/(2*2) = .25 -> .9 - .6*.5 = .6
    # particle 1: a1 = 2/(2*2) = .5,  a2 = .25         -> .9 - .6*.75 = .45
    # particle 2: a1 = .5, a2 = .5 (it is the gbest)   -> .3
    # particle 3: a1 = 1/20 = .05, a2 = .5             -> .9 - .6*.55 = .57
    np.testing.assert_allclose(w, [0.6, 0.45, 0.3, 0.57], rtol=1e-14)
    # other limits: w_min=0.2, w_max=1.0, one particle
    w = apso_inertia([8.0], [4.0], 2.0, w_min=0.2, w_max=1.0)
    # a1 = 4/16 = .25, a2 = 2/8 = .25 -> 1 - .8*.5 = .6
    np.testing.assert_allclose(w, [0.6], rtol=1e-14)


def test_apso_inertia_zero_costs():
    # 0/0 -> 0.5 ("successful"); 0/x -> 0
    w = apso_inertia([0.0, 3.0], [0.0, 0.0], 0.0)
    # p0: .5 + .5 -> .3;  p1: a1 = 0/6 = 0, a2 = 0/0 -> .5 -> .9 - .3 = .6
    np.testing.assert_allclose(w, [0.3, 0.6], rtol=1e-14)
    w = apso_inertia([6.0], [2.0], 0.0)  # a1 = 1/6, a2 = 0
    np.testing.assert_allclose(w, [0.9 - 0.6 / 6], rtol=1e-14)


def test_apso_inertia_negative_costs_are_shifted_by_swarm_minimum():
    w = apso_inertia([-1.0, 3.0], [-1.0, 1.0], -1.0)
    # shift by m = -1: current [0, 4], pbest [0, 2], gbest 0
    # p0: 0/0, 0/0 -> .3;  p1: a1 = 2/8 = .25, a2 = 0/2 = 0 -> .75
    np.testing.assert_allclose(w, [0.3, 0.75], rtol=1e-14)
    np.testing.assert_array_equal(w, apso_inertia([0.0, 4.0], [0.0, 2.0],
                                                  0.0))
    # the shift is the minimum over current, pbest and gbest together
    w = apso_inertia([5.0, -2.0], [1.0, -2.0], -2.0)
    # m = -2: current [7, 0], pbest [3, 0], gbest 0
    np.testing.assert_allclose(w, [0.9 - 0.6 * (3 / 14), 0.3], rtol=1e-14)
    # positive costs are NOT shifted (eq 4.5 verbatim)
    w = apso_inertia([5.0], [3.0], 1.0)
    np.testing.assert_allclose(w, [0.9 - 0.6 * (0.3 + 1 / 6)], rtol=1e-14)


def test_apso_inertia_inf_nan_and_minus_inf():
    # inf/inf -> 0, x/inf -> 0
    w = apso_inertia([np.inf, np.inf, 5.0], [np.inf, 2.0, 2.0], 2.0)
    # p0: 0 + 0 -> .9; p1: a1 = 0, a2 = 2/4 -> .6; p2: .2 + .5 -> .48
    np.testing.assert_allclose(w, [0.9, 0.6, 0.48], rtol=1e-14)
    np.testing.assert_allclose(apso_inertia([np.inf], [np.inf], np.inf),
                               [0.9])
    # NaN is +inf
    np.testing.assert_array_equal(apso_inertia([np.nan, 5.0], [2.0, 2.0], 2.0),
                                  apso_inertia([np.inf, 5.0], [2.0, 2.0], 2.0))
    # -inf: the -inf entries become 0 after the shift, all others +inf
    w = apso_inertia([-np.inf, 1.0], [-np.inf, 1.0], -np.inf)
    np.testing.assert_allclose(w, [0.3, 0.9], rtol=1e-14)
    assert np.all(np.isfinite(w))


def test_apso_inertia_stays_in_range_for_consistent_costs():
    rng = np.random.default_rng(0)
    for shift in (0.0, -50.0, 1e6):
        cur = rng.exponential(size=40) + shift
        pb = cur - rng.uniform(0, 1, 40) * (cur - cur.min())
        w = apso_inertia(cur, pb, pb.min())
        assert np.all((w >= 0.3 - 1e-15) & (w <= 0.9 + 1e-15))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(0, 1),
                          st.floats(0, 1)), min_size=1, max_size=12),
       st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_apso_inertia_in_range_property(rows, wa, wb):
    """Any sign of cost: with gbest <= pbest <= current, w is in range."""
    w_min, w_max = min(wa, wb), max(wa, wb)
    cur = np.array([r[0] for r in rows])
    lo = cur.min() - 10.0
    pb = cur - np.array([r[1] for r in rows]) * (cur - lo)
    pb = np.minimum(pb, cur)
    g = pb.min() - np.array(rows[0][2]) * 5.0
    w = apso_inertia(cur, pb, g, w_min, w_max)
    tol = 1e-12 * max(1.0, w_max)
    assert np.all(np.isfinite(w))
    assert np.all((w >= w_min - tol) & (w <= w_max + tol))


@pytest.mark.parametrize("variant,band", [("thesis", (0.3, 0.9)),
                                          ("adaptive", (0.65, 0.7298))])
def test_apso_history_inertia_is_eq45_of_the_run(variant, band):
    """The weights used in the run equal eq 4.5 recomputed from every cost
    the run evaluated (pbest = running minimum per particle), in the
    variant's band; for 'adaptive' with F_p known only as improved (ratio 1)
    or not (ratio 0)."""
    n, it = 8, 12
    rec = Recorder(quartic)
    res = apso(rec, BOUNDS3, popsize=n, maxiter=it, rng=9, variant=variant)
    F = np.array(rec.values).reshape(it + 1, n)
    W = res.history.inertia
    assert W.shape == (it + 1, n) and np.all(np.isnan(W[0]))
    pbest = np.minimum.accumulate(F, axis=0)
    for k in range(1, it + 1):
        cur = F[k - 1]
        if variant == "adaptive":
            cur = np.where(np.isfinite(cur) & (cur <= pbest[k - 1]), pbest[k - 1], np.inf)
        expect = apso_inertia(cur, pbest[k - 1], pbest[k - 1].min(), *band)
        np.testing.assert_array_equal(W[k], expect)


def _thesis_apso_transcription(f, lo, hi, n, maxiter, seed):
    """Eqs 4.1-4.5 written out particle by particle, dimension by dimension,
    with the thesis's settings (c1 = c2 = 2, w in [0.3, 0.9]), a velocity
    clamp of 20 % of the range and absorbing walls; the random numbers are
    drawn in the order the docs give (initial positions, then r1 and r2 per
    iteration, each particle-major)."""
    gen = np.random.default_rng(seed)
    d = len(lo)
    span = [hi[j] - lo[j] for j in range(d)]
    vmax = [0.2 * s for s in span]
    u = gen.random((n, d))
    x = [[lo[j] + u[i, j] * span[j] for j in range(d)] for i in range(n)]
    v = [[0.0] * d for _ in range(n)]
    fx = [f(np.array(xi)) for xi in x]
    pb = [list(xi) for xi in x]
    pf = list(fx)
    best = [min(pf)]
    for _ in range(maxiter):
        g = pf.index(min(pf))
        r1, r2 = gen.random((n, d)), gen.random((n, d))
        for i in range(n):
            a1 = pf[i] / (2.0 * fx[i])           # eq 4.5
            a2 = pf[g] / (2.0 * pf[i])
            w = 0.9 - (0.9 - 0.3) * (a1 + a2)
            for j in range(d):                   # eq 4.1, clamp
                vij = (w * v[i][j] + 2.0 * r1[i, j] * (pb[i][j] - x[i][j])
                       + 2.0 * r2[i, j] * (pb[g][j] - x[i][j]))
                vij = min(max(vij, -vmax[j]), vmax[j])
                xij = x[i][j] + vij              # eq 4.2, absorbing wall
                if xij < lo[j] or xij > hi[j]:
                    xij, vij = min(max(xij, lo[j]), hi[j]), 0.0
                x[i][j], v[i][j] = xij, vij
        fx = [f(np.array(xi)) for xi in x]
        for i in range(n):                       # eq 4.3
            if fx[i] < pf[i]:
                pb[i], pf[i] = list(x[i]), fx[i]
        best.append(min(pf))                     # eq 4.4
    g = pf.index(min(pf))
    return np.array(pb[g]), pf[g], np.array(best)


def test_apso_thesis_variant_is_eq45_as_written():
    """variant='thesis' is eqs 4.1-4.5 with the thesis's settings: compare
    with an independent scalar transcription (positive costs, so eq 4.5
    applies verbatim)."""
    def f(x):
        return quartic(x) + 1.0

    lo, hi = [b[0] for b in BOUNDS3], [b[1] for b in BOUNDS3]
    x, fun, best = _thesis_apso_transcription(f, lo, hi, 9, 25, 11)
    res = apso(f, BOUNDS3, popsize=9, maxiter=25, rng=11, variant="thesis")
    np.testing.assert_allclose(res.history.best, best, rtol=1e-12, atol=0)
    np.testing.assert_allclose(res.x, x, rtol=1e-12, atol=1e-14)
    assert res.fun == pytest.approx(fun, rel=1e-12)


def test_apso_defaults_are_the_variants_settings():
    kw = dict(popsize=8, maxiter=10, rng=3)
    assert_identical(apso(quartic, BOUNDS3, **kw),
                     apso(quartic, BOUNDS3, variant="adaptive", c1=1.49618,
                          c2=1.49618, w_min=0.65, w_max=0.7298, **kw))
    for v in ("thesis", "linear"):
        assert_identical(apso(quartic, BOUNDS3, variant=v, **kw),
                         apso(quartic, BOUNDS3, variant=v, c1=2.0, c2=2.0,
                              w_min=0.3, w_max=0.9, **kw))


def test_apso_adaptive_elitist_learning_moves():
    """Each iteration the ceil(n/10) particles with the worst personal best
    are evaluated at the previous global best with at most one coordinate
    changed."""
    n, it, d = 20, 15, 4
    rec = Recorder(quartic_rows, vectorized=True)
    bounds = [(-2.0, 2.0)] * d
    apso(rec, bounds, popsize=n, maxiter=it, rng=5, vectorized=True)
    X = np.array(rec.points).reshape(it + 1, n, d)
    F = np.array(rec.values).reshape(it + 1, n)
    pbest_f = np.minimum.accumulate(F, axis=0)
    m = 2  # ceil(20 / 10)
    n_changed = []
    for k in range(1, it + 1):
        # the personal bests before iteration k, and the global best
        idx = np.argmin(F[:k], axis=0)
        pbest = X[idx, np.arange(n)]
        g = int(np.argmin(pbest_f[k - 1]))
        worst = np.argsort(pbest_f[k - 1], kind="stable")[n - m:]
        for i in worst:
            diff = X[k, i] != pbest[g]
            assert diff.sum() <= 1, (k, i)
            n_changed.append(int(diff.sum()))
    assert np.mean(n_changed) > 0.8  # a perturbation nearly always moves


def test_apso_adaptive_initial_swarm_is_log_uniform_over_decades():
    """On positive bounds spanning >= 3 decades the initial swarm of the
    default variant is log-uniform (each decade gets the same share: a
    Kolmogorov-Smirnov test against U(log lo, log hi)); a coordinate whose
    bounds contain 0 or span fewer decades stays uniform; 'thesis' and pso
    stay uniform everywhere."""
    from scipy import stats

    n = 400
    bounds = [(1e-3, 1e3), (-1.0, 1.0), (1.0, 500.0)]

    def first_batch(method, **kw):
        rec = Recorder(quartic_rows, vectorized=True)
        method(rec, bounds, popsize=n, maxiter=1, rng=3, vectorized=True,
               **kw)
        return np.array(rec.points[:n])

    X = first_batch(apso)
    assert np.all((X >= [b[0] for b in bounds]) & (X <= [b[1] for b in bounds]))
    assert stats.kstest(np.log10(X[:, 0]), stats.uniform(-3, 6).cdf).pvalue > 0.01
    assert stats.kstest(X[:, 1], stats.uniform(-1, 2).cdf).pvalue > 0.01
    assert stats.kstest(X[:, 2], stats.uniform(1, 499).cdf).pvalue > 0.01
    for method, kw in ((apso, {"variant": "thesis"}), (pso, {})):
        Xu = first_batch(method, **kw)
        assert stats.kstest(Xu[:, 0], stats.uniform(1e-3, 1e3 - 1e-3).cdf).pvalue > 0.01


def test_apso_adaptive_sphere_5d_below_1e_8():
    res = apso(sphere, [(-5.12, 5.12)] * 5, popsize=30, maxiter=150, rng=0,
               vectorized=True)
    assert res.success and res.fun < 1e-8 and res.nfev == 30 * 151
    assert np.max(np.abs(res.x)) < 1e-4


@pytest.mark.parametrize("seed", [0, 1])
def test_shifted_problem_gives_shifted_result(opt, seed):
    """Shifting the function and the bounds by s shifts the minimiser by s
    (sphere, so every run converges)."""
    s = np.array([3.0, -7.5, 100.0, 0.25, -40.0])
    bounds = [(-5.0, 5.0)] * 5
    a = opt(sphere, bounds, popsize=30, maxiter=200, rng=seed,
            vectorized=True)
    b = opt(lambda X: sphere(X - s), [(-5.0 + si, 5.0 + si) for si in s],
            popsize=30, maxiter=200, rng=seed, vectorized=True)
    assert a.fun < 1e-6 and b.fun < 1e-6
    np.testing.assert_allclose(b.x - s, a.x, atol=2e-3)
    np.testing.assert_allclose(b.x, s, atol=2e-3)


def _median_best(method, f, b, seeds, **kw):
    return float(np.median([method(f, [(-b, b)] * 10, popsize=30,
                                   maxiter=199, rng=s, vectorized=True,
                                   **kw).fun for s in seeds]))


@pytest.mark.parametrize("f,b", [(rastrigin, 5.12), (rosenbrock, 2.048),
                                 (ackley, 32.768)],
                         ids=["rastrigin", "rosenbrock", "ackley"])
def test_apso_adaptive_beats_thesis_and_pso_at_equal_budget(f, b):
    """10-D, 30 x 200 evaluations, median of 5 seeds."""
    seeds = range(5)
    ours = _median_best(apso, f, b, seeds)
    assert ours < _median_best(apso, f, b, seeds, variant="thesis")
    assert ours < _median_best(pso, f, b, seeds)
    assert ours < _median_best(pso, f, b, seeds, w=0.7298, c1=1.49618,
                               c2=1.49618)


def test_apso_linear_variant_band_closes_at_w_min():
    res = apso(quartic, BOUNDS3, popsize=8, maxiter=10, rng=0,
               variant="linear")
    np.testing.assert_allclose(res.history.inertia[-1], 0.3, rtol=1e-15)


def test_pso_inertia_schedule():
    res = pso(quartic, BOUNDS3, popsize=6, maxiter=11, rng=0)
    w = res.history.inertia
    assert np.isnan(w[0])
    np.testing.assert_allclose(w[1:], np.linspace(0.9, 0.4, 11), rtol=1e-14)
    res = pso(quartic, BOUNDS3, popsize=6, maxiter=4, rng=0, w=0.7298)
    np.testing.assert_array_equal(res.history.inertia[1:], 0.7298)


def test_pso_thesis_settings_stay_in_bounds():
    """The thesis's standard PSO (w = 1, c = 2) only survives by the clamp."""
    rec = Recorder(_scalar(sphere))
    res = pso(rec, [(-5.0, 5.0)] * 4, popsize=10, maxiter=30, rng=0, w=1.0)
    P = np.array(rec.points)
    assert np.all(np.abs(P) <= 5.0) and np.isfinite(res.fun)


# --------------------------------------------------------------------------
# bad input: clear errors before any evaluation
# --------------------------------------------------------------------------
def _never_called(x):
    raise AssertionError("func must not be evaluated on invalid input")


BAD_COMMON = [
    (dict(bounds=[(0.0, 1.0), (2.0, 1.0)]), ValueError,
     r"bounds\[1\] has low > high: \(2.0, 1.0\)"),
    (dict(bounds=[(0.0, np.inf)]), ValueError, r"finite.*bounds\[0\]"),
    (dict(bounds=[(np.nan, 1.0)]), ValueError, r"finite.*bounds\[0\]"),
    (dict(bounds=[0.0, 1.0]), ValueError, r"bounds.*shape"),
    (dict(popsize=1), ValueError, r"popsize must be >= \d+, got 1"),
    (dict(popsize=10.5), TypeError, r"popsize must be an int"),
    (dict(maxiter=0), ValueError, r"maxiter must be >= 1, got 0"),
    (dict(rng="seed"), TypeError, r"rng .*'seed'"),
    (dict(rng=np.random.RandomState(0)), TypeError, r"rng .*RandomState"),
    (dict(rng=-1), ValueError, r"rng seed"),
    (dict(x0=[5.0, 0.0]), ValueError, r"x0\[0\] = 5.0 is outside"),
    (dict(x0=[0.5]), ValueError, r"x0 must have shape"),
    (dict(callback=3), TypeError, r"callback"),
    (dict(workers=0), ValueError, r"workers"),
    (dict(workers="2"), TypeError, r"workers"),
    (dict(patience=0), ValueError, r"patience"),
    (dict(ftol=-1.0), ValueError, r"ftol"),
    (dict(func=3), TypeError, r"func must be callable"),
]


@pytest.mark.parametrize("kw,exc,match", BAD_COMMON,
                         ids=[f"{list(k)[0]}-{i}" for i, (k, _, _) in
                              enumerate(BAD_COMMON)])
def test_bad_input_raises_before_evaluation(opt, kw, exc, match):
    args = dict(func=_never_called, bounds=[(0.0, 1.0), (0.0, 1.0)],
                popsize=10, maxiter=5)
    args.update(kw)
    with pytest.raises(exc, match=match):
        opt(args.pop("func"), args.pop("bounds"), **args)


BAD_SWARM = [
    (dict(c1=-0.1), ValueError, r"c1 must be >= 0.0, got -0.1"),
    (dict(c2=-2), ValueError, r"c2 must be >= 0.0, got -2"),
    (dict(vmax=0.0), ValueError, r"vmax"),
    (dict(boundary="wrap"), ValueError, r"boundary"),
]


@pytest.mark.parametrize("kw,exc,match", BAD_SWARM)
def test_bad_swarm_input(swarm, kw, exc, match):
    with pytest.raises(exc, match=match):
        swarm(_never_called, [(0.0, 1.0)], popsize=5, maxiter=3, **kw)


def test_bad_apso_and_pso_specific_input():
    with pytest.raises(ValueError, match=r"w_min must be <= w_max.*0.9.*0.3"):
        apso(_never_called, [(0, 1)], w_min=0.9, w_max=0.3)
    with pytest.raises(ValueError, match="variant"):
        apso(_never_called, [(0, 1)], variant="fuzzy")
    # the variant's default w_max (0.7298 for 'adaptive') is named
    with pytest.raises(ValueError, match=r"w_min=0.8, w_max=0.7298"):
        apso(_never_called, [(0, 1)], w_min=0.8)
    with pytest.raises(TypeError, match=r"c1 must be a real number"):
        apso(_never_called, [(0, 1)], c1="2")
    with pytest.raises(ValueError, match=r"w must be >= 0.0, got -0.5"):
        pso(_never_called, [(0, 1)], w=-0.5)
    with pytest.raises(ValueError, match=r"w must be a float or a"):
        pso(_never_called, [(0, 1)], w=(0.9, 0.6, 0.4))
    with pytest.raises(ValueError, match=r"w_min must be <= w_max"):
        apso_inertia([1.0], [1.0], 1.0, w_min=0.9, w_max=0.3)
    with pytest.raises(ValueError, match=r"popsize must be >= 5, got 4"):
        differential_evolution(_never_called, [(0, 1)], popsize=4)


def test_nan_cost_is_worst_counted_and_reported(opt):
    rec = Recorder(nan_half)
    res = opt(rec, [(-2.0, 2.0)] * 2, popsize=10, maxiter=20, rng=0)
    n_nan = int(np.sum(np.isnan(rec.values)))
    assert n_nan > 0
    assert res.n_nonfinite == n_nan
    assert res.success and np.isfinite(res.fun) and res.x[0] <= 1.0
    assert f"{n_nan} returned NaN (treated as +inf)" in res.message
    assert not np.any(np.isnan(res.history.best))
    assert not np.any(np.isnan(res.population_energies))


def test_all_nan_cost_is_a_failure(opt):
    res = opt(lambda x: float("nan"), [(0.0, 1.0)], popsize=6, maxiter=3,
              rng=0)
    assert not res.success and res.status == 4
    assert res.fun == np.inf and res.n_nonfinite == res.nfev
    assert "no finite cost" in res.message


@pytest.mark.parametrize("bad", [lambda X: np.sum(X ** 2, axis=1)[:, None],
                                 lambda X: np.sum(X ** 2),
                                 lambda X: np.sum(X ** 2, axis=1)[:-1]],
                         ids=["column", "scalar", "short"])
def test_vectorized_wrong_shape(opt, bad):
    with pytest.raises(ValueError,
                       match=r"vectorized func must return shape \(10,\).*"
                             r"\(popsize, ndim\).*got shape"):
        opt(bad, [(0.0, 1.0)] * 3, popsize=10, maxiter=3, rng=0,
            vectorized=True)


def test_scalar_func_returning_array(opt):
    with pytest.raises(ValueError, match=r"func must return a scalar.*"
                                         r"shape \(3,\)"):
        opt(lambda x: x ** 2, [(0.0, 1.0)] * 3, popsize=10, maxiter=3, rng=0)


def test_vectorized_with_maplike_workers_rejected(opt):
    with pytest.raises(TypeError, match="vectorized"):
        opt(quartic_rows, BOUNDS3, popsize=10, maxiter=3, vectorized=True,
            workers=map)


# --------------------------------------------------------------------------
# plotting
# --------------------------------------------------------------------------
def test_plot_convergence():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {name: o(quartic, BOUNDS3, popsize=8, maxiter=10, rng=0)
            for name, o in OPTIMIZERS.items()}
    fig, ax = plt.subplots()
    out = plot_convergence(runs, ax=ax)
    assert out is ax
    assert [ln.get_label() for ln in ax.get_lines()] == list(runs)
    positive = all(np.all(r.history.best > 0) for r in runs.values())
    assert ax.get_yscale() == ("log" if positive else "symlog")
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(),
                                  runs["pso"].history.best)
    plt.close(fig)


# -- the bound protocol (func.accepts_bound) ---------------------------------------------
def _censoring(func):
    """func with accepts_bound: above its bound a row gets bound + 1 (not its value)."""
    seen = []

    def f(X, bound=None):
        v = func(X)
        seen.append(bound is not None)
        if bound is None:
            return v
        return np.where(v > bound, bound + 1.0, v)

    f.accepts_bound = True
    return f, seen


@pytest.mark.parametrize("opt,kw", [(pso, {}), (apso, {}), (apso, {"variant": "thesis"}),
                                    (apso, {"variant": "linear"})])
def test_a_bounded_func_gives_the_same_run_bit_for_bit(opt, kw):
    """A func that only tells "not better than pbest" (any value above the bound) for the
    points that do not improve gives pso and apso(variant='adaptive') the same x, fun,
    personal bests and history of bests; the variants whose weights need every value
    (eq 4.5 as printed, 'linear') never get a bound."""
    from quadctl.optimize.functions import rastrigin

    b = [(-5.12, 5.12)] * 4
    ref = opt(rastrigin, b, popsize=12, maxiter=30, rng=7, vectorized=True, **kw)
    f, seen = _censoring(rastrigin)
    res = opt(f, b, popsize=12, maxiter=30, rng=7, vectorized=True, **kw)
    bounded = opt is pso or kw.get("variant", "adaptive") == "adaptive"
    assert any(seen) == bounded and not seen[0]  # never for the initial swarm
    assert np.array_equal(res.x, ref.x) and res.fun == ref.fun
    assert np.array_equal(res.pbest_energies, ref.pbest_energies)
    assert np.array_equal(res.history.best, ref.history.best)
