"""The compiled closed loop against scipy's solve_ivp, python-control, itself and hand checks."""

import importlib
import math
import sys
from pathlib import Path

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import quadctl as qc
from quadctl.thesis.scenarios import THESIS_PARAMS, thesis_model
import quadctl.simulation as sim
from quadctl import _compile
from quadctl.channels import ATTITUDE_ALTITUDE, CHANNELS
from quadctl.simulation import closed_loop

DATA = Path(__file__).resolve().parent / "data"
P = THESIS_PARAMS
# gains within the airframe's authority at 15 degrees (no rotor saturates)
GENTLE = qc.PIDGains(roll_kp=1.5, roll_ki=0.2, roll_kd=0.4, pitch_kp=1.5, pitch_ki=0.2,
                     pitch_kd=0.4, yaw_kp=0.05, yaw_ki=0.005, yaw_kd=0.03, altitude_kp=3.0,
                     altitude_ki=0.5, altitude_kd=2.0)


def _ivp_reference(model, controller, scenario, t_eval):
    """Integrate the closed-loop vector field with solve_ivp (rtol 1e-10), references
    evaluated by the scenario."""
    cl = closed_loop(model, controller, scenario, backend="vm")
    K = controller.gains.to_vector()
    params = scenario.params or model.params
    Pv, PC, d = params.to_vector(), model.params.to_vector(), np.zeros(model.nd)
    x0 = scenario.initial_state()
    if x0.size < model.nx:  # rotor-speed states start at hover
        x0 = np.r_[x0, np.full(model.nx - x0.size, params.hover_speed)]
    z0 = np.r_[x0, np.zeros(controller.n_states)]

    def f(t, z):
        return np.asarray(cl.field(z, cl.reference_inputs(t)[0], K, Pv, PC, d)).ravel()

    sol = solve_ivp(f, (0, t_eval[-1]), z0, method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=t_eval)
    assert sol.success
    return sol.y.T


def _rk4_run(actuation):
    model = thesis_model(actuation=actuation)   # the model tests/data/make_references.py writes
    pid = qc.PID(GENTLE, loop_output="wrench")   # eqs 4.7-4.10 as printed, as the reference
    sc = qc.Scenario.tilt(15, t_final=5.0)
    r = qc.simulate(model, pid, sc)
    assert not r.diverged
    assert not r.saturated.any()  # smooth vector field: no clipping in this run
    return model, pid, sc, r, np.arange(0, len(r.t), 250)


def _stored_ivp(actuation):
    """tests/data/rk4_solve_ivp.npz (tests/data/make_references.py: solve_ivp, rtol
    1e-10, on the closed loop written again in numpy), checked to be of this run."""
    ref = np.load(DATA / "rk4_solve_ivp.npz")
    assert tuple(ref["gain_names"]) == qc.PIDGains.names()
    np.testing.assert_array_equal(ref["gains"], GENTLE.to_vector())
    for name, v in zip(ref["param_names"], ref["params"]):
        assert getattr(P, str(name)) == v, name
    return ref["t"], ref[f"{actuation}_x"], ref[f"{actuation}_xc"]


@pytest.mark.parametrize("actuation", ["wrench", "rotor_speed", "voltage"])
def test_rk4_matches_stored_solve_ivp(actuation):
    """The RK4 roll at 1 ms against solve_ivp's solution of the same closed loop."""
    model, pid, sc, r, idx = _rk4_run(actuation)
    t, x, xc = _stored_ivp(actuation)
    np.testing.assert_allclose(r.t[idx], t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.x[idx], x, atol=1e-6, rtol=0)
    np.testing.assert_allclose(r.xc[idx], xc, atol=1e-6)


@pytest.mark.slow  # solve_ivp at rtol 1e-10 on the CasADi field called from Python: ~1 min
@pytest.mark.parametrize("actuation", ["wrench", "rotor_speed", "voltage"])
def test_rk4_matches_solve_ivp(actuation):
    """The same comparison live, solve_ivp on the closed loop's own vector field; and
    the stored reference is still what its script computes and what this gives."""
    model, pid, sc, r, idx = _rk4_run(actuation)
    ref = _ivp_reference(model, pid, sc, r.t[idx])
    np.testing.assert_allclose(r.x[idx], ref[:, :model.nx], atol=1e-6, rtol=0)
    np.testing.assert_allclose(r.xc[idx], ref[:, model.nx:model.nx + pid.n_states], atol=1e-6)
    t, x, xc = _stored_ivp(actuation)
    sys.path.insert(0, str(DATA))
    try:
        import make_references
    finally:
        sys.path.remove(str(DATA))
    t_live, x_live, xc_live = make_references.rk4_solve_ivp(actuation)
    np.testing.assert_allclose(t, t_live, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x, x_live, rtol=0, atol=1e-9)
    np.testing.assert_allclose(xc, xc_live, rtol=0, atol=1e-9)
    # two implementations of the closed loop, one solution
    np.testing.assert_allclose(x, ref[:, :model.nx], rtol=0, atol=1e-8)
    np.testing.assert_allclose(xc, ref[:, model.nx:model.nx + pid.n_states], rtol=0, atol=1e-8)


def test_batch_equals_single_runs():
    model = qc.QuadrotorModel()
    pid = qc.PID()
    sc = qc.Scenario.tilt(15, t_final=3.0)
    gains = [qc.PIDGains.preset(n) for n in ("trial_and_error", "pso", "apso")]
    params = [P, P.replace(mass=0.6), P.replace(mass=0.55, Ixx=8e-3)]
    batch = qc.simulate_batch(model, pid, sc, gains=gains, params=params, workers=2)
    for g, p, rb in zip(gains, params, batch):
        rs = qc.simulate(model, pid, sc, gains=g, params=p)
        np.testing.assert_allclose(rb.x, rs.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rb.u, rs.u, rtol=0, atol=1e-12)
        assert rb.cost == pytest.approx(rs.cost, rel=1e-12)
    costs = qc.evaluate_cost(model, pid, sc, gains=gains, params=params, workers=2)
    np.testing.assert_allclose(costs.cost, [r.cost for r in batch], rtol=1e-12)
    fs = costs.final_state
    ok = np.isfinite(fs[0])
    assert ok[[0, 2, 4, 6]].all() and not ok[[8, 10]].any()  # x, y pruned from the cost path
    np.testing.assert_allclose(fs[:, ok], [r.x[-1][ok] for r in batch], atol=1e-12)


def test_batch_over_initial_states():
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=1.0)
    x0 = np.zeros((2, 12))
    x0[:, 6] = 3.0
    x0[1, 0] = 0.1
    rs = qc.simulate_batch(model, qc.PID(), sc, x0=x0)
    assert rs[0].x[0, 0] == 0.0 and rs[1].x[0, 0] == 0.1
    with pytest.raises(ValueError, match="batch sizes"):
        qc.simulate_batch(model, qc.PID(), sc, x0=x0, gains=[qc.PIDGains()] * 3)


def test_batch_over_scenarios_equals_single_runs():
    """A batch over scenarios of one loop structure (control rates, tilts, disturbance
    sizes: numbers of the compiled loop) gives each scenario's own run, bit for bit, with
    per-run gains broadcast or given; scenarios of other structures or horizons are
    refused before any run, naming the scenario."""
    model = qc.QuadrotorModel()
    pid = qc.PID()
    base = qc.Scenario.tilt(15, t_final=1.0,
                            disturbances=(qc.Disturbance("fz", -0.2, 0.3, 0.1),))
    other = qc.Scenario.tilt(30, t_final=1.0, disturbances=(qc.Disturbance("fz", 0.4, 0.5, 0.2),))
    scs = [base.replace(control=qc.DigitalLoop(500)), other.replace(control=qc.DigitalLoop(100))]
    gains = [qc.PIDGains.preset("apso"), qc.PIDGains.preset("pso")]
    for g in (None, gains):
        batch = qc.simulate_batch(model, pid, scs, gains=g, workers=2)
        for i, (sc, rb) in enumerate(zip(scs, batch)):
            rs = qc.simulate(model, pid, sc, gains=None if g is None else g[i])
            np.testing.assert_array_equal(rb.x, rs.x)
            np.testing.assert_array_equal(rb.u, rs.u)
            assert rb.cost == rs.cost and rb.control == sc.control
            assert rb.label == f"run {i}"
    with pytest.raises(ValueError, match=r"scenario\[1\].*another closed loop"):
        qc.simulate_batch(model, pid, [scs[0], qc.Scenario.tilt(15, t_final=1.0)])
    with pytest.raises(ValueError, match=r"scenario\[1\].*steps"):
        qc.simulate_batch(model, pid, [scs[0], scs[1].replace(t_final=2.0)])
    with pytest.raises(ValueError, match="batch sizes"):
        qc.simulate_batch(model, pid, scs, gains=gains * 2)
    with pytest.raises(TypeError, match=r"scenario\[1\]"):
        qc.simulate_batch(model, pid, [scs[0], np.zeros(12)])
    with pytest.raises(TypeError, match="simulate_batch"):
        qc.simulate(model, pid, scs)


def test_compiled_equals_vm():
    if _compile.compiler() is None:
        pytest.skip("no C compiler")
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=3.0)
    rc = qc.simulate(model, qc.PID(), sc, backend="c")
    rv = qc.simulate(model, qc.PID(), sc, backend="vm")
    assert closed_loop(model, qc.PID(), sc, backend="c").backend == "c"
    assert closed_loop(model, qc.PID(), sc, backend="vm").backend == "vm"
    assert (rc.backend, rv.backend) == ("c", "vm")
    # the same IEEE operations in the same order (no FMA contraction): bit for bit
    np.testing.assert_array_equal(rc.x, rv.x)
    np.testing.assert_array_equal(rc.u, rv.u)
    assert rc.cost == rv.cost


def test_falls_back_to_vm_without_compiler(monkeypatch):
    monkeypatch.setattr(_compile, "compiler", lambda: None)
    sim.clear_cache()
    sc = qc.Scenario.tilt(15, t_final=0.5)
    cl = closed_loop(qc.QuadrotorModel(), qc.PID(), sc)
    assert cl.backend == "vm"
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(), sc)
    assert r.t[-1] == 0.5
    sim.clear_cache()  # later tests compile again


def test_divergence_is_reported_not_nan():
    model = qc.QuadrotorModel()
    bad = qc.PIDGains().replace(roll_kp=-50.0)
    sc = qc.Scenario.tilt(15, t_final=5.0)
    r = qc.simulate(model, qc.PID(bad), sc)
    assert r.diverged and 0 < r.t_diverged < 5.0
    assert np.all(np.isfinite(r.x)) and np.all(np.abs(r.x[:, 0]) < math.pi / 2)
    assert r.t[-1] == pytest.approx(r.t_diverged - sc.dt)
    assert r.cost == math.inf
    c = qc.evaluate_cost(model, qc.PID(), sc, gains=[bad, qc.PIDGains()])
    assert c.diverged.tolist() == [True, False]
    assert c.t_diverged[0] == pytest.approx(r.t_diverged)
    assert c.cost[0] == math.inf and np.isfinite(c.cost[1])
    assert "unstable" in c.reasons[0]


def test_user_bound_ends_run():
    sc = qc.Scenario.tilt(15, t_final=5.0, ).replace(bounds={"z": 3.5})
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(), sc)
    assert r.diverged
    # the run stops at the first step that would cross z = 3.5
    assert r.x[-1, 6] < 3.5
    full = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=5.0))
    first = full.t[np.argmax(full["z"] >= 3.5)]
    assert r.t_diverged == pytest.approx(first)


def test_saturation_is_flagged_and_finite():
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(55, t_final=2.0)
    r = qc.simulate(model, qc.PID.preset("trial_and_error"), sc)
    assert r.saturated.any()
    assert np.all(np.isfinite(r.wrench)) and np.all(r.omega >= 0)


def test_in_loop_cost_matches_trapezoid_of_result():
    for kind in ("ise", "iae", "itae", "itse"):
        cost = qc.Cost(kind)
        r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=5.0),
                        cost=cost)
        assert r.cost == pytest.approx(cost.evaluate(r), rel=1e-5)


def test_effort_cost():
    cost = qc.Cost("ise", effort=0.01)
    sc = qc.Scenario.tilt(15, t_final=3.0)
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(GENTLE), sc, cost=cost)
    r0 = qc.simulate(qc.QuadrotorModel(), qc.PID(GENTLE), sc, cost=qc.Cost("ise"))
    assert r.cost > r0.cost
    assert r.cost == pytest.approx(cost.evaluate(r), rel=1e-4)


def test_disturbance_and_reference_signals():
    d = qc.Disturbance("z", -2.0, start=1.0, duration=0.5)
    ref = qc.SmoothStep(3.0, 4.0, 0.5, 2.0)
    sc = qc.Scenario(x0={"z": 3.0}, references={"z": ref}, disturbances=(d,), t_final=3.0)
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(), sc)
    on = (r.t >= 1.0) & (r.t < 1.5)
    assert np.all(r["fz"][on] == -2.0) and np.all(r["fz"][~on] == 0.0)
    np.testing.assert_allclose(r.reference("z"), ref(r.t), atol=1e-12)
    # the climb follows the smooth reference
    assert abs(r["z"][-1] - 4.0) < 0.05


def test_parameter_change_needs_no_rebuild():
    sc = qc.Scenario.tilt(15, t_final=1.0)
    roll = closed_loop(qc.QuadrotorModel(), qc.PID(), sc).traj_roll
    # other gains, masses, setpoints, horizons and steps: the same roll (one compiled loop)
    assert closed_loop(qc.QuadrotorModel(P.replace(mass=0.55)), qc.PID.preset("pso"),
                       qc.Scenario.tilt(55, t_final=1.0)).traj_roll is roll
    assert closed_loop(qc.QuadrotorModel(), qc.PID(),
                       sc.replace(t_final=0.5, dt=2e-3)).traj_roll is roll
    # another structure (actuation, hold): another one
    assert closed_loop(qc.QuadrotorModel(actuation="rotor_speed"), qc.PID(), sc).traj_roll \
        is not roll
    assert closed_loop(qc.QuadrotorModel(), qc.PID(),
                       sc.replace(sample_and_hold=True)).traj_roll is not roll


def test_result_access():
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0), label="a")
    assert r["roll"] is not None and np.array_equal(r["roll"], r["phi"])
    assert r["U1"].shape == r.t.shape and r["ref_z"][0] == 4.0
    d = r.to_dict()
    assert set(["t", "phi", "U1", "ref_z", "fz", "int_z"]) <= set(d)
    assert "a" in repr(r)
    with pytest.raises(KeyError, match="nope"):
        r["nope"]


def test_bad_inputs():
    m = qc.QuadrotorModel()
    with pytest.raises(ValueError, match="gains"):
        qc.simulate_batch(m, qc.PID(), gains=np.ones((2, 5)))
    with pytest.raises(ValueError, match="x0"):
        qc.simulate(m, qc.PID(), np.zeros(7))
    with pytest.raises(TypeError, match="controller"):
        qc.simulate(m, object())
    with pytest.raises(ValueError, match="dt"):
        qc.Scenario.tilt(15, dt=-1)
    with pytest.raises(ValueError, match="t_final"):
        qc.Scenario.tilt(15, t_final=1.0005)
    with pytest.raises(ValueError, match="channel"):
        qc.Disturbance("wind", 1.0)
    with pytest.raises(ValueError, match="backend"):
        qc.simulate(m, qc.PID(), qc.Scenario.tilt(15, t_final=0.1), backend="gpu")


def test_sample_and_hold_is_piecewise_constant_and_close_to_continuous():
    sc = qc.Scenario.tilt(15, t_final=3.0)
    cont = qc.simulate(qc.QuadrotorModel(), qc.PID(GENTLE), sc)
    held = qc.simulate(qc.QuadrotorModel(), qc.PID(GENTLE), sc.replace(sample_and_hold=True))
    gap = np.abs(held.x - cont.x).max()
    sc2 = sc.replace(dt=5e-4)
    gap2 = np.abs(qc.simulate(qc.QuadrotorModel(), qc.PID(GENTLE), sc2.replace(
        sample_and_hold=True)).x[::2] - qc.simulate(qc.QuadrotorModel(), qc.PID(GENTLE), sc2).x[::2]).max()
    assert 0 < gap < 1e-2 and gap2 / gap == pytest.approx(0.5, abs=0.05)  # first order in dt
    # the held command drives the model: one RK4 step with that constant input
    model = qc.QuadrotorModel()
    x, u, h = held.x[100], held.u[100], sc.dt
    f = lambda v: model.rhs(v, u)  # noqa: E731
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    np.testing.assert_allclose(held.x[101], x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), atol=1e-12)


def test_result_columns_are_the_controllers_outputs():
    """A wrench-output PID on a voltage-level model: u holds the wrench command."""
    r = qc.simulate(qc.QuadrotorModel(actuation="voltage"), qc.PID(),
                    qc.Scenario.tilt(15, t_final=0.5))
    assert r.input_names == ("U1", "U2", "U3", "U4")
    assert r["U1"][0] == r.u[0, 0] and r["U1"][0] > 50.0  # newtons, not volts


def test_specialized_cost_equals_general():
    """Numbers built into the code (tuning's path) give the same costs."""
    sc = qc.Scenario.tilt(15, t_final=3.0)
    gains = [qc.PIDGains.preset(n) for n in ("trial_and_error", "pso", "apso")]
    gains.append(qc.PIDGains().replace(roll_kp=-50.0))  # diverges
    a = qc.evaluate_cost(qc.QuadrotorModel(), qc.PID(), sc, gains=gains)
    b = qc.evaluate_cost(qc.QuadrotorModel(), qc.PID(), sc, gains=gains, specialize=True)
    np.testing.assert_allclose(b.cost[:3], a.cost[:3], rtol=1e-9)
    assert b.diverged.tolist() == a.diverged.tolist() == [False, False, False, True]
    assert b.t_diverged[3] == a.t_diverged[3]


def test_to_pandas():
    pd = pytest.importorskip("pandas")
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=0.5))
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and df.index.name == "t" and len(df) == len(r.t)
    np.testing.assert_array_equal(df["phi"].to_numpy(), r["phi"])
    assert set(r.to_dict()) - {"t"} == set(df.columns)


# -----------------------------------------------------------------------------
# the module layout
# -----------------------------------------------------------------------------
def test_simulation_is_a_module_and_simulate_a_function():
    assert sim.SimulationResult is qc.SimulationResult and sim.simulate is qc.simulate
    assert callable(qc.simulate) and callable(qc.linearize)
    for gone in ("quadctl.simulate", "quadctl.linearize"):
        with pytest.raises(ModuleNotFoundError):
            importlib.import_module(gone)


# -----------------------------------------------------------------------------
# the closed loop as python-control objects
# -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def gentle_loop():
    sc = qc.Scenario.tilt(15, t_final=1.0)
    return closed_loop(qc.QuadrotorModel(), qc.PID(GENTLE), sc)


def test_iosystem_matches_simulate(gentle_loop):
    """python-control's own integrator on the nlsys against quadctl's RK4 roll."""
    cl, sc = gentle_loop, gentle_loop.scenario
    sys_ = cl.as_iosystem()
    assert sys_.state_labels == list(cl.state_names)
    assert sys_.input_labels == list(cl.reference_names)
    assert sys_.output_labels == list(cl.state_names)
    r = qc.simulate(cl.model, cl.controller, sc)
    t = r.t[::10]
    x0 = np.r_[sc.initial_state(), np.zeros(cl.nc)]
    resp = ct.input_output_response(sys_, t, cl.reference_inputs(t).T, x0,
                                    solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11})
    np.testing.assert_allclose(resp.outputs.T, np.c_[r.x, r.xc][::10], atol=1e-4, rtol=0)
    # the plant parameters are python-control parameters
    heavy = ct.input_output_response(sys_, t, cl.reference_inputs(t).T, x0,
                                     params={"mass": 0.6},
                                     solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11})
    r6 = qc.simulate(cl.model, cl.controller, sc, params=P.replace(mass=0.6))
    np.testing.assert_allclose(heavy.outputs[6], r6["z"][::10], atol=1e-4)
    assert abs(heavy.outputs[6, -1] - resp.outputs[6, -1]) > 1e-3  # it did change
    with pytest.raises(ValueError, match="nope"):
        ct.input_output_response(sys_, t[:3], cl.reference_inputs(t[:3]).T, x0,
                                 params={"nope": 1.0})


def test_iosystem_linearization_matches_closed_loop_linearization(gentle_loop):
    cl = gentle_loop
    z_eq = cl.equilibrium()
    lin = cl.linearize(z_op=z_eq)
    assert lin.input_labels == list(cl.reference_names)
    assert lin.state_labels == list(cl.state_names)
    r_eq = np.zeros(len(cl.reference_names))
    r_eq[cl.reference_names.index("ref_z")] = 4.0  # the scenario's final references
    fd = ct.linearize(cl.as_iosystem(), z_eq, r_eq)
    scale = np.abs(lin.A).max()
    np.testing.assert_allclose(fd.A, lin.A, atol=1e-5 * scale)
    np.testing.assert_allclose(fd.B, lin.B, atol=1e-5 * np.abs(lin.B).max())


def test_closed_loop_poles_are_those_of_the_feedback_loops():
    """At hover each channel's loop is C G in unit feedback (python-control's feedback)."""
    from quadctl.loop import pid_tf

    model, pid = qc.QuadrotorModel(), qc.PID.preset("apso")
    cl = closed_loop(model, pid)
    ev = np.linalg.eigvals(cl.linearize().A)
    for ch in ATTITUDE_ALTITUDE:
        T = ct.feedback(pid_tf(pid, ch) * qc.channel_tf(model, ch))
        for pole in T.poles():
            assert np.min(np.abs(ev - pole)) < 1e-6 * max(1.0, abs(pole)), (ch, pole)


def test_equilibrium_holds_the_references_and_refuses_a_tilt():
    cl = closed_loop(qc.QuadrotorModel(), qc.PID())
    z = cl.equilibrium({"altitude": 2.5, "yaw": 0.3})
    names = cl.state_names
    assert z[names.index("z")] == 2.5 and z[names.index("psi")] == 0.3
    r = np.zeros(len(cl.reference_names))
    r[cl.reference_names.index("ref_z")], r[cl.reference_names.index("ref_psi")] = 2.5, 0.3
    zdot = cl.field(z, r, cl.controller.gains.to_vector(), P.to_vector(), P.to_vector(),
                    np.zeros(9))
    np.testing.assert_allclose(np.asarray(zdot).ravel(), 0, atol=1e-9)
    with pytest.raises(ValueError, match="no equilibrium"):
        cl.equilibrium({"roll": 0.2})
    with pytest.raises(ValueError, match="r_op"):
        cl.linearize({"ref_nope": 1.0})
    with pytest.raises(AttributeError, match="no scenario"):
        cl.traj_roll


# -----------------------------------------------------------------------------
# results
# -----------------------------------------------------------------------------
def test_every_dict_key_indexes_the_result():
    r = qc.simulate(qc.QuadrotorModel(actuation="voltage"), qc.PID(),
                    qc.Scenario.tilt(15, t_final=0.2))
    d = r.to_dict()
    assert tuple(d) == r.keys() and len(set(r.keys())) == len(r.keys())
    for k, v in d.items():
        np.testing.assert_array_equal(r[k], v)
        assert v.shape == r.t.shape
    # aliases from the channel table
    for c in CHANNELS:
        for n in c.names:
            np.testing.assert_array_equal(r[n], r[c.state])
            np.testing.assert_array_equal(r[f"ref_{n}"], r.reference(c.state))
    with pytest.raises(TypeError, match="signal name"):
        r[0]


def test_unpacks_like_time_response_data():
    r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=0.2))
    t, y = r
    resp = ct.input_output_response(ct.ss(-1, 1, np.ones((4, 1)), 0), r.t, 0, 1.0)
    t_ct, y_ct = resp
    assert y.shape == y_ct.shape == (4, len(t))  # time along the last axis, as python-control
    np.testing.assert_array_equal(t, r.t)
    for i, c in enumerate(r.channels):
        np.testing.assert_array_equal(y[i], r[c])


def test_dict_gains_everywhere():
    model, pid = qc.QuadrotorModel(), qc.PID.preset("apso")
    sc = qc.Scenario.tilt(15, t_final=0.5)
    g = pid.gains.replace(roll_kp=10.0)
    a = qc.simulate(model, pid, sc, gains={"roll_kp": 10.0})
    b = qc.simulate(model, pid, sc, gains=g)
    np.testing.assert_array_equal(a.x, b.x)
    batch = qc.simulate_batch(model, pid, sc, gains=[{"roll_kp": 10.0}, pid.gains])
    np.testing.assert_array_equal(batch[0].x, b.x)
    c = qc.evaluate_cost(model, pid, sc, gains=[{"roll_kp": 10.0}, {}])
    assert c.cost[0] == pytest.approx(b.cost, rel=1e-12)
    assert c.cost[1] == pytest.approx(qc.simulate(model, pid, sc).cost, rel=1e-12)
    for call in (lambda: qc.simulate(model, pid, sc, gains={"roll_kq": 1.0}),
                 lambda: qc.simulate_batch(model, pid, sc, gains=[{"roll_kq": 1.0}]),
                 lambda: qc.evaluate_cost(model, pid, sc, gains={"roll_kq": 1.0})):
        with pytest.raises(TypeError, match="roll_kq"):
            call()
    with pytest.raises(TypeError, match="SMCGains"):
        qc.evaluate_cost(model, pid, sc, gains=qc.SMCGains())
