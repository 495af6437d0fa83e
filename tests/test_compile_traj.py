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
from quadctl.simulation.closedloop import _direct_helpers, closed_loop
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
