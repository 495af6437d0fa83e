"""The NMPC (quadctl.controllers.mpc): its optimum checked against the KKT
conditions and a second NLP solver, the real-time iteration against the full
solve, hover as an analytic equilibrium, the rotor limits in a saturating
manoeuvre, the closed loop, the options' validation and the exported C."""

import shutil
import subprocess

import numpy as np
import pytest

import casadi as ca
import quadctl as qc
from quadctl.controllers.mpc import NMPC, NMPCWeights, NX
from quadctl.thesis.scenarios import REALISTIC_OMEGA_MAX


@pytest.fixture(scope="module")
def model():
    return qc.QuadrotorModel()


@pytest.fixture(scope="module")
def small():
    return NMPC(horizon=8, rate=50)


def _step_case(nmpc, model, dx=0.5, dz=0.3):
    x0 = model.hover_state(z=1.0)[:NX]
    Y = nmpc.hold_reference(x0)
    Y[8] += dx
    Y[6] += dz
    return x0, Y


def _hover_square(p):
    return p.mass * p.g / (4 * p.Kf)


def test_exported():
    assert qc.NMPC is NMPC and qc.NMPCWeights is NMPCWeights
    assert qc.controllers.NMPC is NMPC


@pytest.mark.parametrize("kwargs, field", [
    ({"horizon": 0}, "NMPC.horizon"), ({"horizon": -3}, "NMPC.horizon"),
    ({"rate": 0.0}, "NMPC.rate"), ({"rate": -50.0}, "NMPC.rate"),
    ({"rate": float("inf")}, "NMPC.rate"), ({"scheme": "exact"}, "NMPC.scheme"),
    ({"iterations": 0}, "NMPC.iterations"), ({"substeps": 0}, "NMPC.substeps"),
    ({"qp_solver": "nope"}, "NMPC.qp_solver")])
def test_bad_options_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        NMPC(**kwargs)


@pytest.mark.parametrize("name", ["q_xy", "r_thrust", "terminal"])
def test_negative_weights_refused(name):
    with pytest.raises(TypeError, match="NMPC.horizon"):
        NMPC(horizon=2.5)
    with pytest.raises(ValueError, match=f"NMPCWeights.{name}"):
        NMPCWeights(**{name: -1.0})
    with pytest.raises(ValueError, match=f"NMPCWeights.{name}"):
        NMPC({name: -0.5})


def test_hover_is_an_equilibrium(model, small):
    """At hover with a reference that holds it, every cost term can be zero
    (the plan: stay, v = 1), so that is the optimum: the hover wrench, no
    deviation, from the full solve and from one RTI step alike."""
    x0 = model.hover_state(z=2.0)[:NX]
    x0[4] = 0.3                                             # any yaw
    Y = small.hold_reference(x0)
    p = model.params
    hover = np.array([p.mass * p.g, 0.0, 0.0, 0.0])
    full = small.solve(model, x0, Y)
    assert full.success and full.cost < 1e-16
    np.testing.assert_allclose(full.u, hover, atol=1e-9)
    w0 = small.initial_guess(model, x0)
    rti = small.rti(model, x0, Y, w0)
    np.testing.assert_allclose(rti.u, hover, atol=1e-12)
    np.testing.assert_allclose(rti.w, w0, atol=1e-12)
    # the prediction model's own statement: the RK4 map holds hover
    F = small.discrete_dynamics(model)
    np.testing.assert_allclose(np.asarray(F(x0, np.ones(4), p.to_vector())).ravel(), x0,
                               atol=1e-14)


def test_full_solve_satisfies_kkt(model, small):
    """The IPOPT optimum checked against the first-order conditions, from
    CasADi's derivatives of the NLP: stationarity of the Lagrangian, the
    shooting gaps closed, the bounds held with complementary multipliers."""
    x0, Y = _step_case(small, model)
    sol = small.solve(model, x0, Y)
    assert sol.success
    nlp = small.nlp(model)
    w, pv = nlp["x"], nlp["p"]
    pnum = np.concatenate([Y.ravel(order="F"), small.gains.to_vector(),
                           model.params.to_vector()])
    lam = ca.SX.sym("lam", nlp["g"].shape[0])
    L = nlp["f"] + ca.dot(lam, nlp["g"])
    grad = ca.Function("grad", [w, lam, pv], [ca.gradient(L, w), nlp["g"]])
    gL, g = (np.asarray(a).ravel() for a in grad(sol.w, sol.lam_g, pnum))
    scale = max(1.0, np.abs(gL).max(), np.abs(sol.lam_x).max())
    assert np.abs(gL + sol.lam_x).max() < 1e-8 * scale
    assert np.abs(g).max() < 1e-10
    lb, ub = small.bounds(model, x0)
    assert np.all(sol.w >= lb - 1e-9) and np.all(sol.w <= ub + 1e-9)
    free = (sol.w > lb + 1e-6) & (sol.w < ub - 1e-6)
    assert np.abs(sol.lam_x[free]).max() < 1e-8 * scale
    np.testing.assert_allclose(sol.X[0], x0, atol=1e-12)


def test_first_input_matches_an_sqp_solver(model, small):
    """A second NLP solver (CasADi's SQP method with qrqp) reaches the same first input."""
    x0, Y = _step_case(small, model)
    ip = small.solve(model, x0, Y)
    sqp = small.solve(model, x0, Y, solver="sqpmethod")
    assert sqp.success
    np.testing.assert_allclose(sqp.u, ip.u, atol=1e-7)
    assert abs(sqp.cost - ip.cost) < 1e-8 * ip.cost


def test_rti_iterated_converges_to_full_solve(model, small):
    """RTI steps at a fixed state from the hover guess are Gauss-Newton SQP
    iterations: they converge to the full solve's optimum."""
    x0, Y = _step_case(small, model)
    full = small.solve(model, x0, Y)
    w = small.initial_guess(model, x0)
    errors = []
    for _ in range(12):
        s = small.rti(model, x0, Y, w)
        w = s.w
        errors.append(np.abs(w - full.w).max())
    assert errors[-1] < 1e-7
    assert errors[-1] < 1e-4 * errors[0]
    np.testing.assert_allclose(s.u, full.u, atol=1e-7)
    # iterations=3 does three of those steps in one call
    s3 = NMPC(horizon=8, rate=50, iterations=3).rti(model, x0, Y, small.initial_guess(model, x0))
    w3 = small.initial_guess(model, x0)
    for _ in range(3):
        w3 = small.rti(model, x0, Y, w3).w
    np.testing.assert_allclose(s3.w, w3, atol=1e-10)


def test_warm_start_is_the_shifted_solution(model, small):
    x0, Y = _step_case(small, model)
    sol = small.rti(model, x0, Y, small.initial_guess(model, x0))
    shifted = small.rti(model, x0, Y, small.initial_guess(model, x0), shift=True).w
    assert sol.lam.shape == (small.n_lam,)
    X, V = small.split(sol.w)
    Xs, Vs = small.split(shifted)
    np.testing.assert_allclose(Xs[:-1], X[1:])
    np.testing.assert_allclose(Vs[:-1], V[1:])
    np.testing.assert_allclose(Vs[-1], V[-1])
    F = small.discrete_dynamics(model)
    np.testing.assert_allclose(Xs[-1], np.asarray(F(X[-1], V[-1],
                                                    model.params.to_vector())).ravel())


@pytest.mark.slow       # 10 s: qrqp active-set steps of a saturating climb on the VM
def test_rotor_limits_respected_in_a_saturating_manoeuvre(model):
    """A 3 m climb with heavy position weights: the unconstrained plan would
    ask for more than the rotors give; the OCP's plan stays within
    [omega_min^2, omega_max^2] (the mixer's inverse of each stage's wrench)
    and touches the upper limit, and in the closed loop the plant never clips
    a command (none saturated)."""
    nmpc = NMPC(NMPCWeights(q_z=400.0, q_xy=200.0), horizon=8, rate=50)
    p = model.params
    x0 = model.hover_state(z=1.0)[:NX]
    Y = nmpc.hold_reference(x0)
    Y[6] += 3.0
    sol = nmpc.solve(model, x0, Y)
    w2 = np.array([np.asarray(model.mixer_inverse(U, p.to_vector())).ravel() for U in sol.U])
    assert w2.max() <= p.omega_max**2 * (1 + 1e-9)
    assert w2.min() >= p.omega_min**2 - 1e-9 * p.omega_max**2
    assert w2.max() >= p.omega_max**2 * (1 - 1e-6)           # the limit binds
    sc = qc.Scenario(x0={"z": 1.0}, references={"z": 4.0}, t_final=0.6, dt=0.02,
                     control=nmpc.digital_loop())
    r = qc.simulate(model, nmpc, sc, backend="vm")
    assert not r.diverged
    assert r.activity.saturated_fraction == 0.0
    assert r.omega.max() >= p.omega_max * (1 - 1e-3)         # it does fly at the limit
    assert r.omega.max() <= p.omega_max + 1e-9
    assert r["z"][-1] > 1.3


@pytest.mark.parametrize("climb", [0.05, 3.0])
def test_riccati_step_is_the_qp_step(model, climb):
    """The Riccati recursion (bounds inactive) and qrqp give the same RTI step;
    in a saturating climb the qrqp branch takes over and the two agree again."""
    g = NMPCWeights(q_z=400.0, q_xy=200.0)
    a, b = NMPC(g, horizon=8), NMPC(g, horizon=8, riccati=False)
    x0 = model.hover_state(z=1.0)[:NX]
    Y = a.hold_reference(x0)
    Y[6] += climb
    Y[8] += 0.2
    w = a.initial_guess(model, x0)
    for _ in range(3):
        sa, sb = a.rti(model, x0, Y, w), b.rti(model, x0, Y, w)
        np.testing.assert_allclose(sa.w, sb.w, atol=1e-9)
        w = sa.w
    hi = model.params.omega_max ** 2 / _hover_square(model.params)
    assert (sa.V.max() > hi - 1e-9) == (climb > 1)


def test_closed_loop_rules(model, small):
    sc = qc.Scenario(x0={"z": 1.0}, references={"z": 1.0}, t_final=0.1, dt=0.02)
    with pytest.raises(ValueError, match="DigitalLoop"):
        qc.simulate(model, small, sc)
    with pytest.raises(ValueError, match="rate"):
        qc.simulate(model, small, sc.replace(control=qc.DigitalLoop(100)))
    with pytest.raises(ValueError, match="scheme='rti'"):
        qc.simulate(model, NMPC(horizon=4, scheme="full"),
                    sc.replace(control=qc.DigitalLoop(50)), backend="vm")


def test_closed_loop_hover_holds(model, small):
    """In the compiled loop (CasADi's VM here) hover with zero error stays put:
    the law's first command is the hover wrench, its warm start unchanged."""
    sc = qc.Scenario(x0={"z": 1.0}, references={"z": 1.0}, t_final=0.2, dt=0.01,
                     control=small.digital_loop())
    r = qc.simulate(model, small, sc, backend="vm")
    p = model.params
    np.testing.assert_allclose(r.u, np.tile([p.mass * p.g, 0, 0, 0], (len(r.u), 1)),
                               atol=1e-9)
    np.testing.assert_allclose(r["z"], 1.0, atol=1e-9)


def test_simulate_mpc_full_scheme_matches_rti_loop(model):
    """The Python loop flies the full solve; the RTI's flight of the same
    short manoeuvre stays within millimetres of it."""
    tr = qc.figure_eight()
    sc = tr.scenario(dt=0.01, t_final=0.4)
    full = qc.simulation.simulate_mpc(model, NMPC(horizon=8, scheme="full"), sc, trajectory=tr)
    rti = qc.simulation.simulate_mpc(model, NMPC(horizon=8), sc, trajectory=tr)
    assert full.x.shape == (21, 12) and full.u.shape == (20, 4)
    assert np.abs(full.x[:, [6, 8, 10]] - rti.x[:, [6, 8, 10]]).max() < 5e-3


@pytest.mark.slow
def test_figure_eight_under_rotor_limits():
    """The 2 m x 1 m, 8 s figure-eight flown by the RTI at 50 Hz, horizon 20,
    on the exact model with thrust-to-weight 2: centimetre tracking, the
    rotors within their limits."""
    m = qc.QuadrotorModel(qc.QuadrotorParams(omega_max=REALISTIC_OMEGA_MAX))
    nmpc = NMPC()
    tr = qc.figure_eight()
    r = qc.simulate(m, nmpc, tr.scenario(dt=0.01, params=m.params)
                    .replace(control=nmpc.digital_loop()))
    assert not r.diverged
    tm = qc.tracking_metrics(r)
    assert max(tm.rmse.values()) < 0.01
    assert r.omega.max() <= REALISTIC_OMEGA_MAX + 1e-9


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_exported_c_computes_the_rti_step(tmp_path, model):
    """The generated C (qrqp inside), compiled with gcc -O2 and called through
    ctypes, gives the RTI step that CasADi's VM gives."""
    import ctypes

    nmpc = NMPC(horizon=5)
    out = nmpc.export_c(model, tmp_path)
    so = tmp_path / "nmpc_rti.so"
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(so), str(out["c"]), "-lm"],
                   check=True)
    x0, Y = _step_case(nmpc, model)
    w = nmpc.initial_guess(model, x0)
    lam = np.zeros(nmpc.n_lam)
    args = [x0, Y.ravel(order="F"), w, lam, nmpc.gains.to_vector(), model.params.to_vector()]
    lib = ctypes.CDLL(str(so))
    fn = out["function"]
    D = ctypes.POINTER(ctypes.c_double)
    ins = [np.ascontiguousarray(a, dtype=float) for a in args]
    outs = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
    arg = (D * fn.sz_arg())(*[a.ctypes.data_as(D) for a in ins])
    res = (D * fn.sz_res())(*[o.ctypes.data_as(D) for o in outs])
    iw = (ctypes.c_longlong * (fn.sz_iw() + 1))()
    wk = (ctypes.c_double * (fn.sz_w() + 1))()
    assert lib.nmpc_rti(arg, res, iw, wk, 0) == 0
    ref = fn(x0, Y, w, lam, nmpc.gains.to_vector(), model.params.to_vector())
    for o, e in zip(outs, ref):
        np.testing.assert_allclose(o, np.asarray(e).ravel(), atol=1e-10)
