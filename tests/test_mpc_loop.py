"""The NMPC's closed loop (a discrete law calling a CasADi Function): the law
evaluated only at its samples (Python callbacks count the calls, of a test law
and of the NMPC's own RTI; the loop against a hand-rolled one calling
``NMPC.rti_function`` at each sample), quadctl's C of call nodes against
CasADi's VM (a small step with two callees; the NMPC's compiled loop, the
rotor limits binding), a campaign and a region of attraction with the NMPC,
the cost model's price of a call, and the loops of laws without calls
unchanged (their emitted C and their step's instruction count against the
graph built without the sampled-call wrapper).

On an empty compile cache the NMPC loop's library (half a minute of gcc on
two shared cores) dominates this file's time; with it cached the file runs in
about 10 s.
"""

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl import _compile
from quadctl.campaigns import Uniform, default_template, montecarlo, region_of_attraction
from quadctl.controllers.mpc import NX, NMPCWeights
from quadctl.simulation import closedloop, parts
from quadctl.simulation.openloop import _step_function

needs_cc = pytest.mark.skipif(_compile.compiler() is None, reason="needs a C compiler")


@pytest.fixture(scope="module")
def model():
    return qc.QuadrotorModel()


@pytest.fixture(scope="module")
def nmpc():
    return qc.NMPC(horizon=5, rate=50)


class _Count(ca.Callback):
    """``f(x) = 1``, counting its evaluations (an external Function: a call node)."""

    def __init__(self):
        ca.Callback.__init__(self)
        self.calls = 0
        self.construct("qc_test_count", {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def eval(self, arg):
        self.calls += 1
        return [ca.DM(1.0)]


_COUNT = _Count()


class _Counted(qc.Controller):
    """A discrete law calling the counter: hover thrust, ``n <- n + count(z)``."""

    discrete_law = True
    state_names = ("n",)

    def law(self, model, x, xc, ref, k, pc):
        P = model.param_dict(pc)
        return qc.ControlLaw(ca.vertcat(P["mass"] * P["g"], 0, 0, 0), xc[0] + _COUNT(x[6]))


def test_a_called_law_runs_only_at_its_samples(model):
    """40 integration steps at 5 per sample: the callback runs at the 8 samples
    the steps start from (the law's state counts them), not at every step, and at
    the last sample (t = 0.2 s, a sample too), whose test and outputs evaluate it
    once each."""
    sc = qc.Scenario(x0={"z": 1.0}, references={"z": 1.0}, t_final=0.2, dt=0.005,
                     control=qc.DigitalLoop(40))
    _COUNT.calls = 0
    r = qc.simulate(model, _Counted(), sc, backend="vm")
    assert not r.diverged and len(r.t) == 41
    assert _COUNT.calls == 8 + 2
    assert r.xc[-1, 0] == 8.0


class _CountedCall(ca.Callback):
    """A Function evaluating ``f`` in Python and counting the evaluations."""

    def __init__(self, f):
        ca.Callback.__init__(self)
        self.f, self.calls = f, 0
        self.construct(f"qc_test_counted_{f.name()}", {})

    def get_n_in(self):
        return self.f.n_in()

    def get_n_out(self):
        return self.f.n_out()

    def get_sparsity_in(self, i):
        return self.f.sparsity_in(i)

    def get_sparsity_out(self, i):
        return self.f.sparsity_out(i)

    def eval(self, arg):
        self.calls += 1
        return self.f.call(arg)


class _CountedNMPC(qc.NMPC):
    """The NMPC with its RTI evaluated through a counter."""

    def _functions(self, model):
        fns = super()._functions(model)
        if not isinstance(fns["rti"], _CountedCall):
            fns["rti"] = _CountedCall(fns["rti"])
        return fns

    def structure_key(self):
        return super().structure_key() + ("counted",)


def test_the_nmpc_rti_runs_only_at_the_samples(model, monkeypatch):
    """The NMPC's own RTI, counted: 15 samples of 4 steps (60 steps), and the last
    sample's test and outputs, 15 + 2 evaluations; without the sampled call (the
    loop as it was) it ran at every step, with the same flight."""
    runs = {}
    for sampled in (True, False):
        if not sampled:
            monkeypatch.setattr(parts, "_at_samples", lambda fire, u, xcd: (u, xcd))
        closedloop.clear_cache()
        nmpc = _CountedNMPC(horizon=5, rate=50)
        sc = qc.Scenario(x0={"z": 0.9}, references={"z": 1.0}, t_final=0.3, dt=0.005,
                         control=nmpc.digital_loop())
        runs[sampled] = (qc.simulate(model, nmpc, sc, backend="vm"),
                         nmpc._functions(model)["rti"].calls)
    closedloop.clear_cache()
    (r, calls), (r_every, calls_every) = runs[True], runs[False]
    assert not r.diverged and len(r.t) == 61
    assert calls == 15 + 2
    assert calls_every >= 60
    np.testing.assert_array_equal(r["z"], r_every["z"])


def _hand_rolled(model, nmpc, sc, sub):
    """The loop by hand: at each sample the RTI on the published state, its wrench
    held over ``sub`` plant RK4 steps."""
    rti = nmpc.rti_function(model)
    step = _step_function(model)
    p = model.params.to_vector()
    k = nmpc.gains.to_vector()
    d = np.zeros(model.nd)
    Y = np.zeros((NX, nmpc.horizon + 1))
    Y[6] = 1.0                                  # the z setpoint; the rest at 0
    x = model.to_integrated(sc.initial_state()[None, :model.nx])[0]
    x12 = model.to_published(x[None, :])[0][:NX]
    xc = nmpc.initial_state(x12, None)
    w, lam = xc[:nmpc.n_w], xc[nmpc.n_w:]
    xs, us = [x12], []
    for _ in range(round(sc.t_final / nmpc.period)):
        u, w, lam = (np.asarray(v).ravel() for v in rti(xs[-1], Y, w, lam, k, p)[:3])
        us.append(u)
        for _ in range(sub):
            x = np.asarray(step(x, u, u, d, d, sc.dt, p)).ravel()
        xs.append(model.to_published(x[None, :])[0][:NX])
    return np.array(xs), np.array(us)


def test_nmpc_loop_is_the_hand_rolled_loop(model, nmpc):
    """The closed loop (the RTI a conditional call) flies what the hand-rolled loop
    flies: the same commands and the same states at the samples, to rounding (the
    two integrate the plant with differently composed RK4 expressions)."""
    sub = 4
    sc = qc.Scenario(x0={"z": 0.7, "x": 0.15, "phi": 0.1},
                     references={"z": 1.0, "x": 0.0, "phi": 0.0},
                     t_final=0.3, dt=nmpc.period / sub, control=nmpc.digital_loop())
    r = qc.simulate(model, nmpc, sc, backend="vm")
    xs, us = _hand_rolled(model, nmpc, sc, sub)
    assert not r.diverged
    assert np.abs(us[:, 0] - us[0, 0]).max() > 0.05       # a manoeuvre, not hover
    np.testing.assert_allclose(r.u[:-1:sub], us, rtol=0, atol=1e-8)
    for name, i in (("phi", 0), ("z", 6), ("dz", 7), ("x", 8)):   # eq 3.25's order
        np.testing.assert_allclose(r[name][::sub], xs[:, i], rtol=0, atol=1e-9)


def _climb(nmpc, t_final=0.4):
    """A 2 m climb and 1.5 m sideways with heavy position weights: the rotor limits
    bind, so the RTI's qrqp branch runs (not only the Riccati step)."""
    law = nmpc.with_gains(NMPCWeights(q_z=400.0, q_xy=200.0))
    sc = qc.Scenario(x0={"z": 0.0}, references={"z": 2.0, "x": 1.5}, t_final=t_final,
                     dt=0.005, control=nmpc.digital_loop())
    return law, sc


@pytest.mark.slow   # half a minute of gcc on an empty cache; the default tier checks the
@needs_cc           # translation of calls against the VM on small callees (emit_c tests)
def test_c_loop_is_the_vm_loop(model, nmpc):
    """The compiled trajectory roll (CasADi's C of the RTI called from quadctl's C of
    the step) and CasADi's VM give the same flight bit for bit, with the rotor limits
    binding (the qrqp branch) for a good part of it."""
    law, sc = _climb(nmpc)
    rc = qc.simulate(model, law, sc, backend="c")
    rv = qc.simulate(model, law, sc, backend="vm")
    assert (rc.backend, rv.backend) == ("c", "vm") and not rc.diverged
    assert (rc.omega >= model.params.omega_max * (1 - 1e-12)).mean() > 0.1
    for name in ("z", "x", "theta", "dtheta"):
        np.testing.assert_array_equal(rc[name], rv[name])
    np.testing.assert_array_equal(rc.u, rv.u)
    np.testing.assert_array_equal(rc.xc, rv.xc)            # the warm starts too


def test_campaign_and_region_of_attraction(model, nmpc):
    """A Monte-Carlo campaign over five plants and a 2 x 2 region of attraction fly
    the NMPC (CasADi's VM here: the C fold is the next test's) with finite costs,
    nothing diverged.  (Not "recovered": this short-horizon NMPC with its default
    weights settles the template's 1 m climb slowly, and from a 10-degree roll it
    diverges, on main as here; the region itself is not what is tested.)"""
    law, sc = _climb(nmpc, 0.3)
    mc = montecarlo(model, law, sc, n=5, params={"mass": Uniform(0.9, 1.1)}, rng=3,
                    metrics=(), rotor=False, backend="vm")
    assert np.isfinite(mc.cost).all() and not mc.diverged.any()
    tpl = default_template(t_final=1.0).replace(dt=0.01, control=nmpc.digital_loop())
    roa = region_of_attraction({"NMPC": (model, nmpc)}, roll=[0, 3], pitch=[0, 3],
                               scenario=tpl, rotor=False, backend="vm")
    assert roa.recovered["NMPC"].shape == (2, 2)
    assert np.isfinite(roa.cost["NMPC"]).all() and not roa.diverged["NMPC"].any()


@pytest.mark.slow
@needs_cc
def test_c_campaign_is_the_vm_campaign(model, nmpc):
    """The campaign in C (the four-lane fold: a group of four plants and one more,
    CasADi's C of the RTI called once per lane) equals the VM's bit for bit.  Slow
    tier: the fold's library takes gcc half a minute or more to build."""
    law, sc = _climb(nmpc, 0.3)
    kw = dict(n=5, params={"mass": Uniform(0.9, 1.1)}, rng=3, metrics=(), rotor=False)
    mc = montecarlo(model, law, sc, backend="c", **kw)
    mv = montecarlo(model, law, sc, backend="vm", **kw)
    assert np.isfinite(mc.cost).all() and not mc.diverged.any()
    np.testing.assert_array_equal(mc.cost, mv.cost)


def _sources(model, ctrl, sc):
    cl = qc.closed_loop(model, ctrl, sc)
    return (cl.traj_roll.step.n_instructions(), cl.traj_roll.source(),
            cl.cost_roll.step.n_instructions(), cl.cost_roll.source())


@pytest.mark.parametrize("ctrl", [qc.PID(), qc.SlidingMode(), qc.Geometric()],
                         ids=lambda c: type(c).__name__)
def test_laws_without_calls_keep_their_loop(model, ctrl, monkeypatch):
    """A digital law without a Function call gets the graph it had before the
    sampled-call wrapper existed: the same instruction counts and the same emitted
    C of both rolls as the loop built with the wrapper switched off."""
    sc = qc.Scenario.tilt(10).replace(t_final=0.1, control=qc.DigitalLoop(250, delay=1))
    closedloop.clear_cache()
    new = _sources(model, ctrl, sc)
    closedloop.clear_cache()
    monkeypatch.setattr(parts, "_at_samples", lambda fire, u, xcd: (u, xcd))
    old = _sources(model, ctrl, sc)
    closedloop.clear_cache()
    assert new == old


def test_cost_model_rents_for_a_flight_and_buys_for_a_campaign(model, nmpc):
    """The roll's price counts the RTI's generated C (a call is one instruction of the
    step, but tens of thousands of statements to build and to run): one 5 s flight at
    1 ms steps costs the VM less than the build (it rents), a campaign of 200 such
    flights more (``auto`` buys the library at once)."""
    sc = qc.Scenario(t_final=5.0, dt=0.001, control=nmpc.digital_loop())
    roll = qc.closed_loop(model, nmpc, sc).cost_roll
    assert roll.callee_statements > 5 * roll.n_instructions
    flight = round(sc.t_final / sc.dt)
    assert flight * roll.vm_seconds_per_step < roll.price < 200 * flight * roll.vm_seconds_per_step
    plain = qc.closed_loop(model, qc.PID(), sc.replace(control=qc.DigitalLoop(250))).cost_roll
    assert plain.callee_statements == 0
    assert plain.price == plain.n_instructions * qc.simulation.rolls.COMPILE_SECONDS_PER_OP


def _two_callees():
    """An SX Function calling two different Functions both named ``g`` (one of them
    twice, one of its outputs unused), with inputs of several sizes."""
    a, b = ca.MX.sym("a", 2), ca.MX.sym("b")
    g1 = ca.Function("g", [a, b], [ca.sin(a) * b, a[0] - b], {"never_inline": True})
    c = ca.MX.sym("c", 3)
    g2 = ca.Function("g", [c], [ca.if_else(c[0] > 0, c * 2, c / 3, True)],
                     {"never_inline": True})
    x = ca.SX.sym("x", 4)
    p, _ = g1(x[:2], x[2])
    q = g2(ca.vertcat(x[3], p))
    r, s = g1(q[:2], x[0] * x[1])
    return ca.Function("f", [x], [ca.vertcat(q, r, s + x[3])])


@needs_cc
@pytest.mark.parametrize("lanes", [1, 4])
def test_emitted_calls_compute_the_vm_numbers(lanes):
    """quadctl's C of a step with call nodes (two callees of the same name, one called
    twice, an unused output, a short-circuit switch inside), compiled, gives CasADi's
    VM numbers bit for bit, in one lane and in four."""
    import ctypes

    f = _two_callees()
    assert _compile.calls_a_function(f)
    cal = _compile.Callees()
    body = _compile.emit_c(f, "qc_f", lanes, cal)
    assert len(cal) == 2
    nx, ny, L = 4, f.nnz_out(0), lanes
    T = "double" if L == 1 else "vd"
    get = "x[i]" if L == 1 else "x[l * 4 + i]"
    wrap = (f"void qc_test(const double *x, double *y) {{\n  {T} xi[{nx}], yo[{ny}];\n"
            f"  const {T} *in[1] = {{xi}}; {T} *out[1] = {{yo}};\n  int i, l = 0;\n"
            + ("" if L == 1 else f"  for (l = 0; l < {L}; ++l)\n")
            + f"  for (i = 0; i < {nx}; ++i) xi[i]{'' if L == 1 else '[l]'} = {get};\n"
            f"  qc_f(in, out);\n"
            + ("" if L == 1 else f"  for (l = 0; l < {L}; ++l)\n")
            + f"  for (i = 0; i < {ny}; ++i) y[l * {ny} + i] = yo[i]{'' if L == 1 else '[l]'};\n"
            + "  (void)l;\n}\n")
    src = _compile.c_prelude(L) + cal.source() + body + wrap
    lib = _compile.compile_library(f"qc_test_calls{L}", src, ("-pthread",))
    rng = np.random.default_rng(7)
    X = rng.normal(size=(L, nx))
    X[0, 3] = -abs(X[0, 3])                  # both branches of the switch
    X[-1, 3] = abs(X[-1, 3])
    Y = np.empty((L, ny))
    P = ctypes.POINTER(ctypes.c_double)
    lib.qc_test(X.ctypes.data_as(P), Y.ctypes.data_as(P))
    want = np.array([np.asarray(f(xr)).ravel() for xr in X])
    np.testing.assert_array_equal(Y, want)
