"""Nothing silently wrong on the simulation side.

The finiteness rule (a NaN or infinite sample is divergence, on every
result path), batch arguments checked against what they will be used as,
and bad arguments rejected before any expression is built or compiled.
The expected divergence times follow from where a reference is made to turn
NaN, not from what the code returned before.
"""

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
import quadctl.simulation.runs as runs
from quadctl import _compile
from quadctl.scenarios import Reference
from quadctl.simulation import closed_loop

T_FINAL = 0.5
DT = 1e-3


@dataclass(frozen=True)
class TurnsNaN(Reference):
    """``value + scale sqrt(t_bad - t)``: finite before ``t_bad``, NaN after.

    ``scale`` is an input of the compiled loop (not a literal zero that
    CasADi would simplify away), so every path sees the same NaN.
    """

    value: float = 4.0
    t_bad: float = 0.20025
    scale: float = 1e-3

    def values(self):
        return (self.value, self.t_bad, self.scale)

    def expression(self, t, q):
        return q[0] + q[2] * ca.sqrt(q[1] - t)


def _scenario(channel="z", t_bad=0.20025, **kw):
    ref = TurnsNaN(4.0 if channel == "z" else 0.0, t_bad)
    return qc.Scenario(x0={"phi": 0.2, "z": 4.0}, references={channel: ref},
                       t_final=T_FINAL, dt=DT, **kw)


def _all_paths(model, controller, sc, backend="auto"):
    """(diverged, t_diverged, cost) from every result path."""
    r = qc.simulate(model, controller, sc, backend=backend)
    rb = qc.simulate_batch(model, controller, sc, gains=[controller.gains] * 2, backend=backend,
                           workers=1)
    c = qc.evaluate_cost(model, controller, sc, gains=[controller.gains] * 2, backend=backend,
                         workers=1)
    cs = qc.evaluate_cost(model, controller, sc, gains=[controller.gains] * 2, backend=backend,
                          workers=1, specialize=True)
    out = [("simulate", r.diverged, r.t_diverged, r.cost)]
    out += [(f"simulate_batch[{i}]", b.diverged, b.t_diverged, b.cost) for i, b in enumerate(rb)]
    out += [(f"evaluate_cost[{i}]", bool(c.diverged[i]), float(c.t_diverged[i]), float(c.cost[i]))
            for i in range(2)]
    out += [(f"specialized[{i}]", bool(cs.diverged[i]), float(cs.t_diverged[i]),
             float(cs.cost[i])) for i in range(2)]
    return r, out


def _assert_diverged_at(out, t_expected):
    for name, div, t_div, cost in out:
        assert div, name
        assert t_div == pytest.approx(t_expected, abs=1e-12), name
        assert cost == math.inf, name


# -- the finiteness rule -----------------------------------------------------------
def test_nan_is_not_below_a_bound_in_casadi():
    """Why the rule cannot be ``mmax(fabs(v)) < bound``: CasADi's max skips NaN."""
    assert float(ca.mmax(ca.fabs(ca.DM([math.nan, 1.0])))) == 1.0


@pytest.mark.parametrize("actuation", ["wrench", "rotor_speed", "voltage"])
@pytest.mark.parametrize("channel", ["z", "x"])
def test_a_reference_turning_nan_is_divergence_on_every_path(actuation, channel):
    """The first sample after t_bad = 0.20025 s is t = 0.201 s: every path stops
    there, cost inf; a reference the law does not use (``x`` for the
    attitude/altitude PID) counts as well, since it is part of the sample."""
    model, ctl = qc.QuadrotorModel(actuation=actuation), qc.PID()
    r, out = _all_paths(model, ctl, _scenario(channel))
    _assert_diverged_at(out, 0.201)
    assert len(r.t) == 201 and r.t[-1] == pytest.approx(0.2)
    for a in (r.x, r.xc, r.u, r.wrench, r.omega, r.references, r.disturbance):
        assert np.isfinite(a).all()


@pytest.mark.parametrize("channel", ["z", "x"])
def test_the_last_sample_is_tested_too(channel):
    """NaN from t_bad = 0.49975 s: only the last sample (t = 0.5 s, no step
    after it) is bad; every path, the cost-only ones included, says so."""
    r, out = _all_paths(qc.QuadrotorModel(), qc.PID(), _scenario(channel, t_bad=0.49975))
    _assert_diverged_at(out, 0.5)
    assert len(r.t) == 500


def test_sample_and_hold_follows_the_same_rule():
    _, out = _all_paths(qc.QuadrotorModel(), qc.PID(), _scenario(sample_and_hold=True))
    _assert_diverged_at(out, 0.201)


def test_the_vm_follows_the_same_rule():
    _, out = _all_paths(qc.QuadrotorModel(), qc.PID(), _scenario(), backend="vm")
    _assert_diverged_at(out, 0.201)


def test_a_bad_first_sample_is_divergence_at_t0():
    """NaN from t = 0: no good sample, diverged at t = 0, cost inf."""
    r, out = _all_paths(qc.QuadrotorModel(), qc.PID(), _scenario(t_bad=-1.0))
    _assert_diverged_at(out, 0.0)
    assert len(r.t) == 0 and r.x.shape == (0, 12)
    assert "diverged at t = 0.000 s" in repr(r) and r.saturation_fraction == 0.0


def test_finite_runs_are_unchanged_by_the_rule():
    """A reference that stays finite: no divergence, finite costs equal on all paths."""
    sc = _scenario(t_bad=1.0)
    r, out = _all_paths(qc.QuadrotorModel(), qc.PID(), sc)
    assert not r.diverged and len(r.t) == 501
    costs = [c for _, d, _, c in out]
    assert not any(d for _, d, _, _ in out)
    np.testing.assert_allclose(costs, costs[0], rtol=1e-9)


def test_out_of_range_marks_the_time_of_the_first_bad_sample():
    """A state bound: the first sample beyond it is t_diverged, t[-1] one step
    before; a first sample already beyond it is divergence at t = 0."""
    sc = qc.Scenario.tilt(15, t_final=2.0).replace(bounds={"z": 3.5})
    full = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=2.0))
    first = full.t[np.argmax(full["z"] > 3.5)]
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(), sc)
    assert r.diverged and r.t_diverged == pytest.approx(first)
    assert r.t[-1] == pytest.approx(r.t_diverged - sc.dt)
    c = qc.evaluate_cost(qc.QuadrotorModel(), qc.PID(), sc)
    assert c.t_diverged[0] == pytest.approx(first) and c.cost[0] == math.inf
    # phi starts at 15 deg = 0.26 rad, beyond a 0.1 rad bound
    sc0 = qc.Scenario.tilt(15, t_final=T_FINAL).replace(bounds={"phi": 0.1})
    r0, out = _all_paths(qc.QuadrotorModel(), qc.PID(), sc0)
    _assert_diverged_at(out, 0.0)
    assert len(r0.t) == 0


@dataclass(frozen=True)
class _PDGains(qc.Gains):
    kp: float = 3.0   # N/m
    kd: float = 2.0   # N s/m


class _AltitudeWithCeiling(qc.Controller):
    """An altitude PD plus ``1e-3 sqrt(4.5 - z)``: its command is NaN above z = 4.5 m."""

    gains_type = _PDGains

    def law(self, model, x, xc, ref, k, pc):
        K, P = _PDGains.symbols(k), model.param_dict(pc)
        U1 = (P["mass"] * P["g"] + K["kp"] * (ref("z") - x[6]) + K["kd"] * (ref("z", 1) - x[7])
              + 1e-3 * ca.sqrt(4.5 - x[6]))
        return qc.ControlLaw(ca.vertcat(U1, 0, 0, 0), ca.SX(0, 1))


@pytest.mark.parametrize("hold", [False, True])
def test_a_nan_command_is_divergence_at_its_sample(hold):
    """The command turns NaN at the first sample with z > 4.5 (the wrench
    level would clip a NaN command to a finite wrench).  The same run with
    a bound |z| < 4.5 stops at that same sample: the times must agree."""
    sc = qc.Scenario(x0={"z": 3.0}, references={"z": 6.0}, t_final=3.0, sample_and_hold=hold)
    ctl = _AltitudeWithCeiling()
    r, out = _all_paths(qc.QuadrotorModel(), ctl, sc)
    bounded = qc.simulate(qc.QuadrotorModel(), ctl, sc.replace(bounds={"z": 4.5}))
    assert bounded.diverged and 0.1 < bounded.t_diverged < 3.0
    _assert_diverged_at(out, bounded.t_diverged)
    assert np.isfinite(r.u).all() and np.isfinite(r.wrench).all() and r["z"][-1] <= 4.5


# -- linearizations never hand on a non-finite Jacobian ------------------------------
class _Cusp(qc.Controller):
    """Altitude PD plus ``sqrt(|phi|)``: not differentiable at phi = 0."""

    gains_type = _PDGains

    def law(self, model, x, xc, ref, k, pc):
        K, P = _PDGains.symbols(k), model.param_dict(pc)
        U1 = P["mass"] * P["g"] + K["kp"] * (ref("z") - x[6]) - K["kd"] * x[7]
        return qc.ControlLaw(ca.vertcat(U1, -ca.sqrt(ca.fabs(x[0])), 0, 0), ca.SX(0, 1))


def test_closed_loop_linearize_refuses_a_non_finite_jacobian():
    cl = closed_loop(qc.QuadrotorModel(), _Cusp())
    with pytest.raises(ValueError, match=r"Jacobian A is not finite .*d dphi' / d phi"):
        cl.linearize(z_op=cl.model.hover_state(z=0.0))
    # away from the cusp it linearizes
    z = cl.model.hover_state(z=0.0)
    z[0] = 0.1
    assert np.isfinite(cl.linearize(z_op=z).A).all()


class _CuspState(_Cusp):
    """A controller state obeying ``s' = 1 - sqrt(|s|)``: infinite slope at s = 0."""

    state_names = ("s",)

    def law(self, model, x, xc, ref, k, pc):
        law = super().law(model, x, xc, ref, k, pc)
        return qc.ControlLaw(law.u, ca.vertcat(1 - ca.sqrt(ca.fabs(xc[0]))))


def test_equilibrium_refuses_a_non_finite_newton_step():
    with pytest.raises(ValueError, match=r"equilibrium: .* not finite"):
        closed_loop(qc.QuadrotorModel(), _CuspState()).equilibrium()


class _NaNJacobianModel(qc.QuadrotorModel):
    """A model whose Jacobian d dz'/d z is NaN (as the priority allocation's was)."""

    @property
    def jacobians(self):
        base = super().jacobians

        def f(x, u, p, d):
            A, B, Bd = (np.array(v, dtype=float) for v in base(x, u, p, d))
            A[7, 6] = math.nan
            return A, B, Bd
        return f


def test_linearize_refuses_a_non_finite_jacobian():
    with pytest.raises(ValueError, match=r"Jacobian A is not finite .*1 entries; d dz' / d z"):
        qc.linearize(_NaNJacobianModel())
    with pytest.raises(ValueError, match=r"Jacobian A is not finite"):
        qc.channel_tf(_NaNJacobianModel(), "altitude")


# -- arguments: non-finite initial states and unusable parameters --------------------
def test_nan_in_x0_is_rejected_naming_x0():
    sc = qc.Scenario.tilt(15, t_final=T_FINAL)
    m = qc.QuadrotorModel()
    i = m.state_names.index("psi")
    x0 = sc.initial_state().copy()
    x0[i] = math.nan
    msg = rf"x0\[1\] must be finite; x0\[1\]\[{i}\] \(psi\) is nan"
    with pytest.raises(ValueError, match=msg):
        qc.simulate_batch(m, qc.PID(), sc, x0=[sc.initial_state(), x0])
    with pytest.raises(ValueError, match=r"x0 must be finite"):
        qc.evaluate_cost(m, qc.PID(), sc, x0=x0)
    with pytest.raises(ValueError, match=r"x0 must be finite"):
        qc.simulate(m, qc.PID(), x0, t_final=T_FINAL)
    x0[i] = math.inf
    with pytest.raises(ValueError, match=r"x0 must be finite"):
        qc.simulate_batch(m, qc.PID(), sc, x0=x0)


def test_voltage_model_with_zero_rotor_inertia_is_rejected():
    """Jr = 0 is a legitimate limit at the wrench and rotor-speed levels (no
    gyroscopic term) but the voltage-level motor law divides by it."""
    sc = qc.Scenario.tilt(15, t_final=T_FINAL)
    p0 = qc.QuadrotorParams().replace(Jr=0.0)
    mv = qc.QuadrotorModel(actuation="voltage")
    with pytest.raises(ValueError, match=r"params\.Jr must be > 0"):
        qc.simulate(mv, qc.PID(), sc, params=p0)
    with pytest.raises(ValueError, match=r"params\[1\]\.Jr must be > 0"):
        qc.simulate_batch(mv, qc.PID(), sc, params=[qc.QuadrotorParams(), p0])
    with pytest.raises(ValueError, match=r"Jr must be > 0"):
        qc.evaluate_cost(mv, qc.PID(), sc.replace(params=p0))
    for act in ("wrench", "rotor_speed"):   # the VM: whether it runs, not its numbers
        r = qc.simulate(qc.QuadrotorModel(actuation=act), qc.PID(), sc, params=p0, backend="vm")
        assert not r.diverged and np.isfinite(r.cost)


# -- batch arguments checked against their use -----------------------------------
def test_simulate_takes_one_parameter_set():
    p = qc.QuadrotorParams()
    with pytest.raises(TypeError, match="simulate_batch"):
        qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=T_FINAL),
                    params=[p, p.replace(mass=0.6)])
    with pytest.raises(TypeError, match="simulate_batch"):
        qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=T_FINAL),
                    gains=[qc.PIDGains(), qc.PIDGains()])


def test_mixed_gain_classes_name_the_index_and_class():
    with pytest.raises(TypeError, match=r"gains\[1\].*PIDGains.*SMCGains"):
        qc.simulate_batch(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=T_FINAL),
                          gains=[qc.PIDGains(), qc.SMCGains()])
    with pytest.raises(TypeError, match=r"gains\[1\] is str"):
        qc.evaluate_cost(qc.QuadrotorModel(), qc.PID(), gains=[qc.PIDGains(), "fast"])


@pytest.mark.parametrize("kw, exc, pattern", [
    (dict(params=[qc.QuadrotorParams(), "heavy"]), TypeError,
     r"params\[1\] must be QuadrotorParams"),
    (dict(params=[]), ValueError, r"params: an empty sequence"),
    (dict(params={"mass": 0.6}), TypeError, r"params must be QuadrotorParams"),
    (dict(gains=np.ones((2, 11))), ValueError, r"12 columns"),
    (dict(gains=np.zeros((0, 12))), ValueError, r"empty batch"),
    (dict(gains=np.full((2, 12), np.nan)), ValueError, r"gains\[0\]\[0\] \(roll_kp\) is nan"),
    (dict(x0=np.zeros((2, 11))), ValueError, r"x0\[0\] must have 12 entries"),
    (dict(x0=[np.zeros(12), np.zeros(11)]), ValueError, r"x0 must be one initial state"),
    (dict(x0=np.zeros((2, 2, 12))), ValueError, r"x0 must have shape"),
    (dict(x0="hover"), TypeError, r"x0 must be an array"),
    (dict(gains=[qc.PIDGains()] * 2, x0=np.zeros((3, 12))), ValueError, r"batch sizes disagree"),
    (dict(gains=[qc.PIDGains()] * 2, labels=["a"]), ValueError, r"labels must have 2 entries"),
    (dict(gains=[qc.PIDGains()] * 2, labels="ab"), TypeError, r"single str"),
    (dict(gains=[qc.PIDGains()] * 2, labels=["a", 2]), TypeError, r"labels\[1\] must be a str"),
    (dict(workers=0), ValueError, r"workers must be an integer >= 1"),
    (dict(workers=2.0), TypeError, r"workers must be an integer"),
    (dict(cost="nope"), ValueError, r"nope"),
])
def test_bad_batch_arguments_fail_before_any_work(monkeypatch, kw, exc, pattern):
    """Each raises with a message naming the argument, before the closed loop is built."""
    def no_work(*a, **k):
        raise AssertionError("the closed loop was built before the arguments were checked")

    monkeypatch.setattr(runs, "closed_loop", no_work)
    with pytest.raises(exc, match=pattern):
        qc.simulate_batch(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=T_FINAL),
                          **kw)


def test_a_list_of_scenarios_is_refused_where_one_run_is_made():
    """simulate and evaluate_cost run one scenario: a list is refused, pointing to
    simulate_batch, which runs a list of one loop structure (test_simulation)."""
    sc = qc.Scenario.tilt(15, t_final=T_FINAL)
    for f in (qc.simulate, qc.evaluate_cost):
        with pytest.raises(TypeError, match=r"one Scenario .* got a list of 2 scenarios.*"
                                            r"simulate_batch"):
            f(qc.QuadrotorModel(), qc.PID(), [sc, sc])


def test_wrong_length_initial_state_names_expected_and_actual():
    with pytest.raises(ValueError, match=r"x0 must have 16 entries \(phi, .*Omega4\) .* got 13"):
        qc.simulate_batch(qc.QuadrotorModel(actuation="voltage"), qc.PID(),
                          qc.Scenario.tilt(15, t_final=T_FINAL), x0=np.zeros(13))
    # 12 rigid-body states on a voltage-level model: the rotors start at hover (on the VM:
    # the first sample is what is checked)
    r = qc.simulate_batch(qc.QuadrotorModel(actuation="voltage"), qc.PID(),
                          qc.Scenario.tilt(15, t_final=T_FINAL), x0=np.zeros(12),
                          backend="vm")[0]
    assert r.x[0, 12] == pytest.approx(qc.QuadrotorParams().hover_speed)


def test_simulate_checks_its_own_arguments():
    m, sc = qc.QuadrotorModel(), qc.Scenario.tilt(15, t_final=T_FINAL)
    with pytest.raises(TypeError, match="label must be a str"):
        qc.simulate(m, qc.PID(), sc, label=3)
    with pytest.raises(TypeError, match="specialize must be a bool"):
        qc.evaluate_cost(m, qc.PID(), sc, specialize="yes")


def test_numpy_scalars_are_accepted_where_python_numbers_are():
    m, sc = qc.QuadrotorModel(), qc.Scenario.tilt(15)
    r = qc.simulate(m, qc.PID(), sc, t_final=np.float64(0.25), dt=np.float64(1e-3))
    assert r.t[-1] == pytest.approx(0.25) and len(r.t) == 251
    r = qc.simulate(m, qc.PID(), sc, t_final=np.int64(1))
    assert len(r.t) == 1001
    rs = qc.simulate_batch(m, qc.PID(), sc.replace(t_final=0.25), gains=[qc.PIDGains()] * 2,
                           workers=np.int64(2))
    c = qc.evaluate_cost(m, qc.PID(), sc.replace(t_final=0.25), gains=[qc.PIDGains()] * 2,
                         workers=np.int32(1))
    np.testing.assert_allclose(c.cost, [rs[0].cost, rs[1].cost], rtol=1e-9)
    g = qc.simulate(m, qc.PID(), sc.replace(t_final=0.25), gains={"roll_kp": np.float32(2.0)})
    assert g.cost == pytest.approx(qc.simulate(m, qc.PID(), sc.replace(t_final=0.25),
                                               gains={"roll_kp": 2.0}).cost, rel=1e-12)


# -- the compiled-code path ----------------------------------------------------------
def test_backend_c_without_a_compiled_library_says_why(monkeypatch):
    """A build that gives no library (a compiler exists but the build, the
    cache or the load failed, with a warning) is not 'no C compiler'."""
    if _compile.compiler() is None:
        pytest.skip("no C compiler: backend='c' is refused for that reason")
    qc.simulation.clear_cache()
    monkeypatch.setattr(_compile, "build_library",
                        lambda name, src, flags=(): _compile.Build(name, None))
    sc = qc.Scenario.tilt(15, t_final=0.123)
    with pytest.raises(RuntimeError, match=r"could not be compiled \(see the warning above\)"):
        qc.simulate(qc.QuadrotorModel(), qc.PID(), sc, backend="c")
    # 'auto' falls back to the VM and still runs, and says so
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(), sc)
    assert r.backend == "vm" and not r.diverged
    c = qc.evaluate_cost(qc.QuadrotorModel(), qc.PID(), sc, gains=[qc.PIDGains()] * 3)
    assert c.backend == "vm" and c.cost[0] == pytest.approx(r.cost, rel=1e-12)
    qc.simulation.clear_cache()


# -- model functions: wrong lengths are named, not CasADi-internal ---------------------
@pytest.mark.parametrize("args, pattern", [
    ((np.zeros(11), np.zeros(4)), r"x must have 12 entries \(phi, .*\), got shape \(11,\)"),
    ((np.zeros(12), np.zeros(3)), r"u must have 4 entries \(U1, U2, U3, U4\), got shape \(3,\)"),
    ((np.zeros(12), np.zeros(4), None, np.zeros(5)), r"d must have 9 entries"),
    ((np.zeros(12), np.zeros(4), np.ones(3)), r"params must have"),
    ((np.r_[np.nan, np.zeros(11)], np.zeros(4)), r"x must be finite; x\[0\] \(phi\)"),
    (({"rol": 0.1}, np.zeros(4)), r"x: unknown name 'rol'"),
])
def test_model_rhs_names_the_bad_argument(args, pattern):
    with pytest.raises(ValueError, match=pattern):
        qc.QuadrotorModel().rhs(*args)


def test_model_rhs_takes_dicts_and_numpy_scalars():
    m = qc.QuadrotorModel()
    f = m.rhs({"z": np.float32(2.0)}, {"U1": np.float64(m.params.mass * m.params.g)})
    np.testing.assert_allclose(f, 0.0, atol=1e-12)    # hover at z = 2: at rest
    with pytest.raises(ValueError, match=r"z must not be NaN"):
        m.hover_state(z=math.nan)
    with pytest.raises(ValueError, match=r"z must be finite"):
        m.hover_state(z=math.inf)
    assert m.hover_state(z=np.int64(3))[m.state_names.index("z")] == 3.0
