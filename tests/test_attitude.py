"""The quaternion attitude of the default model: the same physics as the Euler-angle
chart, no singularity, a unit quaternion, flips.

Oracles: the chain rule (the published states' derivative is the Euler-angle form's
vector field), the analytic rotation of a constant torque about a principal axis
(``angle = a t^2 / 2``, quaternion ``(cos(angle/2), sin(angle/2) e)``, so a 360
degree turn ends at ``q = -1``), the rotation matrices of eq 3.1, and the tilt of
a quaternion, ``cos(tilt) = 1 - 2 (qx^2 + qy^2)``.  RotorPy's quaternion rigid body
is the independent simulator in ``test_oracle_rotorpy.py``.
"""

import math

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl.airframes import Airframe
from quadctl.model import (QUATERNION_STATE_NAMES, euler_from_quaternion, quaternion_from_euler,
                           rotation_from_quaternion, rotation_matrix)

RNG = np.random.default_rng(20261224)


def _random_state(m, rng, scale=0.6):
    x = rng.normal(size=m.nx) * scale
    if m.rotor_states:
        x[12:] = m.hover_state()[12:] * (1 + 0.05 * rng.normal(size=4))
    return x


@pytest.mark.parametrize("build", [
    lambda: qc.QuadrotorModel(qc.QuadrotorParams(kt_x=0.1, kt_y=0.2, kt_z=0.3, kr_x=0.01,
                                                 kr_y=0.02, kr_z=0.03, Ixy=1e-3, Iyz=-5e-4)),
    lambda: qc.QuadrotorModel(Airframe.preset("crazyflie")),
    lambda: qc.QuadrotorModel(Airframe.preset("hummingbird"), aerodynamics=True),
    lambda: qc.QuadrotorModel(actuation="voltage"),
], ids=["drag-and-products", "crazyflie-lag", "hummingbird-aero", "voltage"])
def test_the_quaternion_dynamics_are_the_euler_angle_form_in_other_coordinates(build):
    """d/dt published(s) = J_published(s) s' equals the Euler-angle form's f(x)."""
    mq = build()
    me = mq.euler_model
    assert mq.attitude == "quaternion" and me.attitude == "euler"
    J = ca.Function("J", [mq.s], [ca.jacobian(mq.published_state(mq.s), mq.s)])
    p = mq.params.to_vector()
    for _ in range(5):
        x = _random_state(mq, RNG)
        u = mq.hover_input() * 1.02
        d = RNG.normal(size=9) * 0.1
        s = mq.to_integrated(x)
        sdot = np.asarray(mq.f_integrated(s, u, p, d)).ravel()
        xdot = np.asarray(me.f(x, u, p, d)).ravel()
        np.testing.assert_allclose(np.asarray(J(s)) @ sdot, xdot, rtol=1e-10,
                                   atol=1e-10 * np.abs(xdot).max())


def test_states_and_quaternions_round_trip_and_match_eq_3_1():
    m = qc.QuadrotorModel()
    X = np.array([_random_state(m, RNG) for _ in range(50)])
    X[:, [0, 4]] = RNG.uniform(-3.1, 3.1, (50, 2))
    X[:, 2] = RNG.uniform(-1.5, 1.5, 50)
    S = m.to_integrated(X)
    assert S.shape == (50, len(QUATERNION_STATE_NAMES))
    np.testing.assert_allclose(np.linalg.norm(S[:, :4], axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(m.to_published(S), X, atol=1e-12)
    for x, s in zip(X[:5], S[:5]):
        R = np.asarray(ca.evalf(rotation_from_quaternion(ca.DM(s[:4]))))
        np.testing.assert_allclose(R, rotation_matrix(x[0], x[2], x[4]), atol=1e-15)
        # the body rates are R_tau eta' (eq 3.2)
        w = np.asarray(ca.evalf(m.euler_rate_matrix(x[0], x[2]))) @ x[[1, 3, 5]]
        np.testing.assert_allclose(s[4:7], w, atol=1e-15)


def test_pitch_near_90_degrees_is_read_accurately():
    """atan2 forms: asin of 2(qw qy - qx qz) would lose half the digits near 90 deg."""
    for theta in (math.pi / 2 - 1e-7, math.pi / 2 - 1e-4, -math.pi / 2 + 1e-6):
        q = quaternion_from_euler(0.3, theta, -0.2)
        phi, th, psi = euler_from_quaternion(*q)
        assert th == pytest.approx(theta, abs=1e-13)
        assert (phi, psi) == pytest.approx((0.3, -0.2), abs=1e-6)
        # the CasADi forms are the same formulas
        qs = quaternion_from_euler(ca.SX(0.3), ca.SX(theta), ca.SX(-0.2))
        assert float(ca.evalf(euler_from_quaternion(*qs)[1])) == th


def _flip(axis, attitude="quaternion", T1=0.25):
    """A 360 degree turn about a principal axis: a constant torque for T1, the
    opposite one for T1 (the rotor gyroscopic term off, ideal actuators)."""
    P = qc.QuadrotorParams(Jr=0.0)
    m = qc.QuadrotorModel(P, ideal_actuators=True, attitude=attitude)
    a = 2 * math.pi / T1**2                              # angle(2 T1) = a T1^2
    inertia, col = {"x": (P.Ixx, 1), "y": (P.Iyy, 2), "z": (P.Izz, 3)}[axis]
    moment = a * inertia / (P.arm_length if axis != "z" else 1.0)
    t = np.linspace(0.0, 2 * T1, 501)
    U = np.zeros((t.size, 4))
    U[:, 0] = P.mass * P.g
    U[:, col] = np.where(t < T1, moment, -moment)
    r = qc.input_response(m, t, U, x0=m.hover_state(z=10.0), interpolation="zoh")
    angle = np.where(t <= T1, 0.5 * a * t**2, a * T1**2 - 0.5 * a * (2 * T1 - t)**2)
    return r, angle


@pytest.mark.parametrize("axis", ["x", "y"])
def test_a_360_degree_flip_follows_the_analytic_rotation(axis):
    r, angle = _flip(axis)
    assert not r.diverged
    e = {"x": 1, "y": 2}[axis]
    q_exact = np.zeros((angle.size, 4))
    q_exact[:, 0], q_exact[:, e] = np.cos(angle / 2), np.sin(angle / 2)
    np.testing.assert_allclose(r.quaternion, q_exact, atol=1e-8)
    assert r.quaternion[-1] == pytest.approx([-1.0, 0.0, 0.0, 0.0], abs=1e-8)  # 2 pi: q -> -q
    np.testing.assert_allclose(np.linalg.norm(r.quaternion, axis=1), 1.0, atol=1e-10)
    # the published Euler angles: level again, the rates back to zero
    assert abs(math.remainder(float(r["phi"][-1]), 2 * math.pi)) < 1e-7
    assert abs(float(r["theta"][-1])) < 1e-7
    assert np.abs(r.x[-1, [1, 3, 5]]).max() < 1e-6
    if axis == "x":   # roll wraps at 180 deg; unwrapped it is the analytic angle
        np.testing.assert_allclose(np.unwrap(r["phi"]), angle, atol=1e-8)
        assert np.abs(r["theta"]).max() < 1e-12
    else:             # pitch folds at 90 deg (roll and yaw jump by 180), R33 = cos(tilt)
        cos_tilt = np.cos(r["phi"]) * np.cos(r["theta"])
        np.testing.assert_allclose(cos_tilt, np.cos(angle), atol=1e-8)
        assert np.degrees(np.abs(r["theta"]).max()) > 89.0


def test_the_quaternion_of_a_result_and_its_signals():
    r, _ = _flip("x")
    assert r.quaternion.shape == (r.t.size, 4)
    np.testing.assert_array_equal(r["qw"], r.quaternion[:, 0])
    assert r.keys()[13:17] == ("qw", "qx", "qy", "qz")
    re = qc.simulate(qc.QuadrotorModel(attitude="euler"), qc.PID(),
                     qc.Scenario.tilt(15, t_final=0.1))
    assert re.quaternion is None and "qw" not in re.keys()


def _tilt_deg(q):
    return np.degrees(np.arccos(np.clip(1 - 2 * (q[:, 1]**2 + q[:, 2]**2), -1.0, 1.0)))


def test_a_tumbling_closed_loop_keeps_a_unit_quaternion_and_the_tilt_rule_ends_it():
    """A destabilising roll gain: by default the run ends at the first sample tilted
    past 90 degrees (upside down); with the tilt limit lifted it tumbles on, its
    quaternion a unit one."""
    m = qc.QuadrotorModel()
    bad = qc.PID(qc.PIDGains().replace(roll_kp=-50.0))
    sc = qc.Scenario.tilt(15, t_final=3.0)
    free = qc.simulate(m, bad, sc.replace(bounds={"phi": math.inf, "theta": math.inf}))
    assert not free.diverged and _tilt_deg(free.quaternion).max() > 150.0
    np.testing.assert_allclose(np.linalg.norm(free.quaternion, axis=1), 1.0, atol=1e-9)
    ended = qc.simulate(m, bad, sc)
    first = free.t[np.argmax(_tilt_deg(free.quaternion) >= 90.0)]
    assert ended.diverged and ended.t_diverged == pytest.approx(first)
    np.testing.assert_array_equal(ended.x, free.x[:ended.t.size])
    c = qc.evaluate_cost(m, bad, sc)
    assert c.diverged[0] and c.t_diverged[0] == pytest.approx(first)


def test_the_quaternion_model_flies_as_the_euler_angle_chart():
    """The same closed loop in the two charts: the same run up to round-off, and the
    same linearization (it is taken in the states of eq 3.25)."""
    sc = qc.Scenario.tilt(15, t_final=2.0)
    mq, me = qc.QuadrotorModel(), qc.QuadrotorModel(attitude="euler")
    a, b = qc.simulate(mq, qc.PID(), sc), qc.simulate(me, qc.PID(), sc)
    np.testing.assert_allclose(a.x, b.x, atol=1e-8)
    assert a.x[0].tolist() == b.x[0].tolist()          # the initial state as given
    la = qc.closed_loop(mq, qc.PID()).linearize()
    lb = qc.closed_loop(me, qc.PID()).linearize()
    np.testing.assert_array_equal(la.A, lb.A)
    assert la.state_labels[:12] == list(qc.STATE_NAMES)


def test_attitude_option_is_checked():
    with pytest.raises(ValueError, match="attitude must be one of"):
        qc.QuadrotorModel(attitude="matrix")
    with pytest.raises(ValueError, match="needs fidelity='exact'"):
        qc.QuadrotorModel(fidelity="thesis", attitude="quaternion")
    assert qc.QuadrotorModel(fidelity="thesis").attitude == "euler"
    assert "attitude='quaternion'" in repr(qc.QuadrotorModel())


@pytest.mark.parametrize("name, bound", [("phi", 0.35), ("theta", 0.3), ("dphi", 1.0)])
def test_a_bound_on_a_published_state_ends_the_run_where_it_is_crossed(name, bound):
    """The bounds read the states of eq 3.25 (roll and pitch through their cosines):
    the run ends at the first sample of the unbounded run beyond the bound, and the
    cost-only path agrees."""
    m = qc.QuadrotorModel()
    bad = qc.PID(qc.PIDGains().replace(roll_kp=-50.0, pitch_kp=-50.0))
    sc = qc.Scenario(x0={"phi": 0.1, "theta": 0.05, "z": 3.0},
                     references={"roll": 0.0, "pitch": 0.0}, t_final=2.0)
    free = qc.simulate(m, bad, sc.replace(bounds={"phi": math.inf, "theta": math.inf}))
    first = free.t[np.argmax(np.abs(free[name]) >= bound)]
    assert np.abs(free[name]).max() > bound
    r = qc.simulate(m, bad, sc.replace(bounds={name: bound}))
    assert r.diverged and r.t_diverged == pytest.approx(first)
    c = qc.evaluate_cost(m, bad, sc.replace(bounds={name: bound}))
    assert c.t_diverged[0] == pytest.approx(first)


@pytest.mark.parametrize("law", [qc.PID(), qc.SlidingMode(), qc.Backstepping(level="wrench")],
                         ids=["PID", "SlidingMode", "Backstepping"])
def test_a_law_on_the_quaternion_reads_its_trigonometry_from_the_rotation(law):
    """substitute_published replaces sin/cos of the published angles by entries of R(q)
    (cos(atan2(y, x)) = x / hypot(x, y)): the law's command is the plain substitution's."""
    from quadctl.controllers.base import RefView
    from quadctl.simulation.parts import ORDERS

    m = qc.QuadrotorModel()
    xs = ca.SX.sym("x", m.nx)
    xc = ca.SX.sym("xc", law.n_states)
    R = ca.SX.sym("R", 6, ORDERS)
    k = ca.SX.sym("k", len(law.gains_type.names()))
    pc = ca.SX.sym("pc", m.np)
    out = law.law(m, xs, xc, RefView(R), k, pc)
    u = ca.vec(out.u)
    s = ca.SX.sym("s", m.n_integrated)
    plain = ca.substitute(u, xs, m.published_state(s))
    fast = m.substitute_published([u], xs, s)[0]
    args = [s, xc, R, k, pc]
    f_plain, f_fast = (ca.Function("f", args, [e]) for e in (plain, fast))

    def trig(f):
        return sum(f.instruction_id(i) in (ca.OP_SIN, ca.OP_COS) for i in range(f.n_instructions()))
    assert trig(f_fast) == 0 < trig(f_plain)
    gains = law.gains.to_vector() if hasattr(law.gains, "to_vector") else np.asarray(
        [getattr(law.gains, n) for n in law.gains_type.names()], float)
    for _ in range(5):
        x = _random_state(m, RNG, scale=0.4)
        x[6] = 3.0
        vals = [m.to_integrated(x), np.zeros(law.n_states), RNG.normal(size=(6, ORDERS)) * 0.1,
                gains, m.params.to_vector()]
        a, b = (np.asarray(f(*vals)).ravel() for f in (f_plain, f_fast))
        np.testing.assert_allclose(b, a, rtol=1e-11, atol=1e-11 * np.abs(a).max())
