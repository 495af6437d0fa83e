"""The compiled trajectory roll: one C loop over CasADi's code of one RK4 step.

Oracles: CasADi's virtual machine running the same closed loop (its
``mapaccum`` roll; the compiled code may fuse a product and a sum into one
FMA, so the two agree to rounding, not bit for bit), the same compiled loop
asked for fewer outputs, and libm's ``fmax``/``fmin`` as CasADi's VM calls
them.
"""

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl import _compile
from quadctl.controllers.position import PositionController
from quadctl.simulation.closedloop import _direct_helpers, _reciprocals, closed_loop
from quadctl.simulation.runs import _prepare
from quadctl.trajectories import figure_eight

needs_cc = pytest.mark.skipif(_compile.compiler() is None, reason="no C compiler")


def _cases():
    tr = figure_eight(2.0, 1.0, 8.0, warmup=2.0, laps=1)
    return [("PID tilt", qc.PID(), qc.Scenario.tilt(15, t_final=0.6)),
            ("backstepping figure-eight", PositionController(qc.Backstepping(level="wrench")),
             tr.scenario(t_final=0.6))]


@needs_cc
@pytest.mark.parametrize("name, ctrl, sc", _cases(), ids=lambda v: v if isinstance(v, str) else "")
def test_compiled_roll_agrees_with_the_vm(name, ctrl, sc):
    model = qc.QuadrotorModel()
    c = qc.simulate(model, ctrl, sc)
    v = qc.simulate(model, ctrl, sc, backend="vm")
    assert len(c.t) == len(v.t) == round(sc.t_final / sc.dt) + 1
    np.testing.assert_array_equal(c.x[0], v.x[0])  # the initial state, as given
    np.testing.assert_allclose(c.x, v.x, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(c.u, v.u, rtol=1e-9, atol=1e-9)
    assert c.diverged == v.diverged


@needs_cc
def test_the_loop_computes_the_same_numbers_whichever_outputs_are_asked_for():
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=0.25)
    cl = closed_loop(model, qc.PID(), sc)
    traj = cl.traj
    assert "External" in repr(traj) or cl.backend == "vm"
    args = [ca.MX.sym(traj.name_in(i), traj.sparsity_in(i)) for i in range(traj.n_in())]
    Z, Y = traj(*args)
    only_z = ca.Function("qc_test_only_z", args, [Z])
    only_y = ca.Function("qc_test_only_y", args, [Y])
    r = qc.simulate(model, qc.PID(), sc)
    _, _, Z0, K, P, PC, S, *_ = _prepare(model, qc.PID(), sc, None, None, None, None, "auto")
    z0, k, p, pc, s = Z0[0], K[0], P[0], PC, S
    full = traj(z0, k, p, pc, s)
    np.testing.assert_array_equal(np.asarray(only_z(z0, k, p, pc, s)), np.asarray(full[0]))
    np.testing.assert_array_equal(np.asarray(only_y(z0, k, p, pc, s)), np.asarray(full[1]))
    np.testing.assert_array_equal(np.asarray(full[0])[:model.nx, :].T, r.x)


@needs_cc
def test_a_batch_repeats_the_single_run_bit_for_bit():
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=0.3)
    p = qc.QuadrotorParams()
    one = qc.simulate(model, qc.PID(), sc, params=p.replace(mass=0.6))
    rs = qc.simulate_batch(model, qc.PID(), sc, params=[p, p.replace(mass=0.6)], workers=2)
    np.testing.assert_array_equal(rs[1].x, one.x)
    np.testing.assert_array_equal(rs[1].u, one.u)


@needs_cc
def test_direct_fmax_fmin_give_what_libm_gives():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("qc_test_fminmax", [ca.vertcat(x, y)], [ca.vertcat(ca.fmax(x, y),
                                                                       ca.fmin(x, y))])
    lib = _compile.compile_function(f)  # CasADi's C: libm's fmax and fmin
    cf = _compile.compile_function(f, source=_direct_helpers(_compile.c_source(f)))
    assert lib is not None and cf is not None
    vals = [0.0, -0.0, 1.0, -2.5, np.inf, -np.inf, np.nan, 5e-324]
    for a in vals:
        for b in vals:
            got = np.asarray(cf([a, b])).ravel()
            ref = np.asarray(lib([a, b])).ravel()
            vm = np.asarray(f([a, b])).ravel()
            # the same numbers as libm's, the sign of a zero included
            assert np.array_equal(got, ref, equal_nan=True), (a, b, got, ref)
            assert (np.signbit(got) == np.signbit(ref))[~np.isnan(ref)].all(), (a, b, got, ref)
            # and as the VM's, up to the sign of a zero (of two equal zeros the
            # VM returns the first, libm the second)
            assert np.array_equal(got, vm, equal_nan=True), (a, b, got, vm)
            if (a == a) != (b == b):  # one NaN: the number
                assert got[0] == got[1] == (a if a == a else b)


# -- the split step: time-only values computed ahead, divisions by them as products -------

def _op_count(f, op):
    return sum(f.instruction_id(i) == op for i in range(f.n_instructions()))


def test_reciprocals_turn_only_divisions_by_time_only_values_into_products():
    """``a / b`` with ``b`` free of the state becomes ``a * (1 / b)``; nothing else changes."""
    z = ca.SX.sym("z", 3)                      # two states and the sample index
    p = ca.SX.sym("p", 2)
    x, v, idx = z[0], z[1], z[2]
    outs = ca.vertcat(x / p[0], v / (p[1] * idx), p[0] / x, (x / p[0]) / v, p[0] / p[1],
                      ca.sin(x) / p[0])
    f = ca.Function("f", [z, p], [outs])
    rebuilt, r, inv = _reciprocals(f, [z, p], (0, 2))
    # one symbol per distinct time-only denominator: p0 and p1 idx
    assert len(r) == 2
    g = ca.Function("g", [z, p, ca.vertcat(*r)], [rebuilt[0]])
    # state / state, time-only / state and time-only / time-only stay divisions
    assert _op_count(g, ca.OP_DIV) == 3 and _op_count(f, ca.OP_DIV) == 7  # x / p0 twice
    rng = np.random.default_rng(3)
    for _ in range(50):
        zv = np.r_[rng.uniform(-2, 2, 2), rng.integers(1, 1000)]
        pv = rng.uniform(0.1, 3, 2)
        rv = [float(e) for e in ca.Function("rv", [z, p], inv)(zv, pv)]
        want = np.asarray(f(zv, pv)).ravel()
        got = np.asarray(g(zv, pv, rv)).ravel()
        # a * (1 / b) is a / b to about one unit in the last place
        np.testing.assert_allclose(got, want, rtol=4.5e-16, atol=0)


@pytest.mark.parametrize("name, ctrl, sc", _cases(), ids=lambda v: v if isinstance(v, str) else "")
def test_the_split_step_computes_the_step(name, ctrl, sc):
    """body(z, pre(idx, ...)) against the step it was split from, on CasADi's VM, at
    random states and sample indices: equal to rounding, and the body has no
    division by a time-only value left."""
    from quadctl.simulation.closedloop import _split_step

    model = qc.QuadrotorModel()
    cl = closed_loop(model, ctrl, sc)
    pre, lanes, body = _split_step(*cl._traj_sym)
    assert "static void" in lanes and pre.nnz_out(0) == body.nnz_in(1)
    step = cl._traj_parts[0]
    _, _, Z0, K, P, PC, S, *_ = _prepare(model, ctrl, sc, None, None, None, None, "vm")
    r = qc.simulate(model, ctrl, sc, backend="vm")
    rng = np.random.default_rng(0)
    for i in rng.integers(0, len(r.t) - 1, 12):
        z = np.r_[r.x[i], r.xc[i], 0.0, 1.0, float(i)] * (1 + 1e-3 * rng.standard_normal(
            cl.nz) * (np.arange(cl.nz) < cl.nz - 3))
        w = np.asarray(pre(np.r_[float(i), K[0], P[0], PC, S])).ravel()
        zb, yb = (np.asarray(v).ravel() for v in body(z, w, K[0], P[0], PC, S))
        zs, ys = (np.asarray(v).ravel() for v in step(z, K[0], P[0], PC, S))
        np.testing.assert_allclose(zb, zs, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(yb, ys, rtol=1e-13, atol=1e-13)


@needs_cc
def test_a_run_frozen_at_a_rejected_step_matches_the_vm_in_every_column():
    """After divergence the compiled loop repeats the frozen sample as the VM does
    (its time-only values are those of its own sample, not of the loop counter)."""
    model = qc.QuadrotorModel()
    tr = figure_eight(2.0, 1.0, 8.0, warmup=2.0, laps=1)
    # a state bound stops the run mid-flight (the first sample with |x| > 2 cm)
    sc = tr.scenario(t_final=1.5).replace(bounds={"x": 0.02})
    ctrl = PositionController(qc.Backstepping(level="wrench"))
    gains = None
    r = qc.simulate(model, ctrl, sc)
    assert r.diverged and 0.5 < r.t_diverged < 1.4, r.t_diverged
    cl = closed_loop(model, ctrl, sc)
    _, _, Z0, K, P, PC, S, *_ = _prepare(model, ctrl, sc, gains, None, None, None, "auto")
    Zc, Yc = (np.asarray(v) for v in cl.traj(Z0[0], K[0], P[0], PC, S))
    Zv, Yv = (np.asarray(v) for v in cl._fun["traj"](Z0[0], K[0], P[0], PC, S))
    n = len(r.t)
    np.testing.assert_allclose(Zc[:, :n], Zv[:, :n], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(Yc[:, :n], Yv[:, :n], rtol=1e-9, atol=1e-9)
    # frozen from sample n on: the same state and outputs in every later column
    assert np.array_equal(Zc[:-1, n:], np.repeat(Zc[:-1, n:n + 1], Zc.shape[1] - n, axis=1))
    np.testing.assert_allclose(Zc[:, n:], Zv[:, n:], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(Yc[:, n:], Yv[:, n:], rtol=1e-9, atol=1e-9)


@needs_cc
def test_without_a_split_the_loop_runs_the_whole_step(monkeypatch):
    """A step that cannot be split (an operation the lane code does not write) runs
    as it is, in the plain loop, with the same numbers to rounding."""
    from quadctl.simulation import closedloop

    model = qc.QuadrotorModel()
    ctrl, sc = _cases()[1][1:]
    split = qc.simulate(model, ctrl, sc)
    monkeypatch.setattr(closedloop, "_split_step", lambda *args: None)
    closedloop.clear_cache()
    try:
        cl = closed_loop(model, ctrl, sc)
        assert cl.backend == "c"
        plain = qc.simulate(model, ctrl, sc)
    finally:
        closedloop.clear_cache()
    np.testing.assert_allclose(plain.x, split.x, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(plain.u, split.u, rtol=1e-12, atol=1e-12)
    vm = qc.simulate(model, ctrl, sc, backend="vm")        # and both against CasADi's VM
    np.testing.assert_allclose(plain.x, vm.x, rtol=1e-9, atol=1e-11)
