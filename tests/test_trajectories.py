"""Trajectories: exact derivatives (against closed forms), rest-to-rest segments,
the warm-up from hover, feasibility against the airframe."""

import math

import numpy as np
import pytest

import quadctl as qc
from quadctl import trajectories as T
from quadctl.scenarios import Scenario


def test_figure_eight_derivatives_match_the_closed_form():
    w, h, P, tw = 2.0, 1.0, 8.0, 2.0
    tr = T.figure_eight(w, h, P, warmup=tw, center=(0.5, -0.5, 1.5))
    om = 2 * math.pi / P
    t = np.linspace(tw + 0.1, tw + 2 * P, 37)           # after the warm-up: tau = t - tw/2
    tau = t - tw / 2
    for order in range(5):
        # d^n/dt^n of A sin(k om tau) = A (k om)^n sin(k om tau + n pi/2)
        x = (w / 2) * om**order * np.sin(om * tau + order * math.pi / 2)
        y = (h / 2) * (2 * om)**order * np.sin(2 * om * tau + order * math.pi / 2)
        if order == 0:
            x, y = x + 0.5, y - 0.5
        got = tr(t, order)
        np.testing.assert_allclose(got[:, 0], x, atol=1e-10)
        np.testing.assert_allclose(got[:, 1], y, atol=1e-10)
        np.testing.assert_allclose(got[:, 2], 1.5 if order == 0 else 0.0, atol=1e-12)


def test_warmup_leaves_hover_at_rest_and_is_smooth_up_to_the_snap():
    tr = T.figure_eight(warmup=2.0)
    for order in range(1, 5):
        np.testing.assert_allclose(tr(0.0, order), 0.0, atol=1e-12)
    eps = 1e-7
    for order in range(5):      # continuous across the end of the warm-up
        a, b = tr(2.0 - eps, order), tr(2.0 + eps, order)
        np.testing.assert_allclose(a, b, atol=1e-4)


def test_circle_speed_and_helix_climb():
    tr = T.circle(radius=1.5, period=6.0, warmup=0.0)
    t = np.linspace(0.0, 6.0, 13)
    np.testing.assert_allclose(np.linalg.norm(tr(t, 1)[:, :2], axis=1), 1.5 * 2 * math.pi / 6.0,
                               rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(tr(t)[:, :2], axis=1), 1.5, rtol=1e-12)
    he = T.helix(radius=1.0, period=8.0, climb=0.3, warmup=0.0)
    np.testing.assert_allclose(he(t, 1)[:, 2], 0.3, rtol=1e-12)


@pytest.mark.parametrize("kind, shape, zero_orders, peak", [
    ("minimum_snap", lambda s: 35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7, (1, 2, 3), 35 / 16),
    ("minimum_jerk", lambda s: 10 * s**3 - 15 * s**4 + 6 * s**5, (1, 2), 15 / 8),
])
def test_waypoint_segments_are_the_rest_to_rest_polynomials(kind, shape, zero_orders, peak):
    pts = [(0, 0, 1), (2, 0, 1), (2, 1, 2)]
    tr = T.waypoints(pts, durations=[4.0, 2.0], dwell=1.0, kind=kind)
    (t1, *w1), (t2, *w2) = tr.waypoints[1:]
    assert (t1, t2) == (4.0, 7.0) and tr.duration == 8.0
    s = np.linspace(0, 1, 11)
    np.testing.assert_allclose(tr(4.0 * s)[:, 0], 2.0 * shape(s), atol=1e-12)
    np.testing.assert_allclose(tr(5.0 + 2.0 * s)[:, 2], 1.0 + shape(s), atol=1e-12)
    for t_end in (0.0, 4.0, 5.0, 7.0):
        for o in zero_orders:
            np.testing.assert_allclose(tr(t_end, o), 0.0, atol=1e-9)
    assert abs(tr(2.0, 1)[0] - peak * 2.0 / 4.0) < 1e-12
    np.testing.assert_allclose(tr(4.5), w1, atol=1e-12)          # rests during the dwell


def test_speed_sets_the_peak_speed():
    tr = T.waypoints([(0, 0, 1), (3, 4, 1)], speed=1.0)
    T_seg = tr.segments[0].end - tr.segments[0].start
    assert T_seg == pytest.approx(35 / 16 * 5.0)
    v = np.linalg.norm(tr(np.linspace(0, T_seg, 401), 1), axis=1)
    assert v.max() == pytest.approx(1.0, rel=1e-6)


def test_missions_share_one_structure():
    a = T.waypoints([(0, 0, 1), (1, 0, 1)], speed=1.0).scenario()
    b = T.waypoints([(0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 0, 2)], speed=1.0).scenario()
    assert a.structure_key() == b.structure_key()
    assert a.references["x"].n_params == b.references["x"].n_params == 1 + 3 * T.MAX_SEGMENTS


def test_steps_hold_and_rise():
    tr = T.steps([(0, 0, 1), (1, 0, 1), (1, 0, 2)], hold=2.0, rise=1.0)
    assert tr(1.9).tolist() == [0.0, 0.0, 1.0]
    assert tr(4.5).tolist() == [1.0, 0.0, 1.0]
    assert tr(tr.duration).tolist() == [1.0, 0.0, 2.0]


def test_scenario_starts_in_hover_at_the_start():
    tr = T.circle(radius=1.0, center=(1.0, 2.0, 3.0), yaw=0.2)
    sc = tr.scenario()
    assert isinstance(sc, Scenario)
    x0 = dict(zip(qc.STATE_NAMES, sc.x0))
    assert (x0["x"], x0["y"], x0["z"], x0["psi"]) == (2.0, 2.0, 3.0, 0.2)
    assert x0["dx"] == x0["dy"] == x0["dz"] == 0.0
    assert sc.t_final == pytest.approx(tr.duration)


def test_feasibility_thrust_and_tilt_are_the_analytic_ones():
    P = qc.QuadrotorParams(kt_x=0.0, kt_y=0.0, kt_z=0.0)
    r, per = 1.0, 4.0
    a = r * (2 * math.pi / per) ** 2                  # centripetal acceleration on the circle
    f = T.circle(r, per, warmup=0.0).feasibility(P)
    lap = f.checks[0]
    assert lap.thrust == pytest.approx(P.mass * math.hypot(a, P.g), rel=1e-9)
    assert lap.tilt == pytest.approx(math.atan2(a, P.g), rel=1e-9)
    assert lap.thrust_limit == pytest.approx(4 * P.Kf * P.omega_max**2, rel=1e-12) and f.feasible
    assert math.isinf(T.circle(r, per, warmup=0.0).feasibility(
        P.replace(omega_max=math.inf)).checks[0].thrust_limit)


def test_infeasible_trajectory_is_refused_before_flying():
    P = qc.QuadrotorParams(omega_max=280.0, kt_x=0.0, kt_y=0.0, kt_z=0.0)
    limit = 4 * P.Kf * 280.0**2
    tr = T.waypoints([(0, 0, 1), (0, 0, 1.5), (0, 0, 3.5)], durations=[2.0, 1.5])
    with pytest.raises(T.InfeasibleTrajectory) as info:
        tr.scenario(params=P)
    msg = str(info.value)
    # the second segment climbs 2 m in 1.5 s: peak acceleration of the minimum-snap
    # polynomial, 2 / 1.5^2 * max s'' of 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7 (= 7.5132...)
    s = np.linspace(0, 1, 200001)
    acc = 2.0 / 1.5**2 * np.max(420 * s**2 - 1680 * s**3 + 2100 * s**4 - 840 * s**5)
    need = P.mass * (acc + P.g)
    assert "segment 2 (waypoint 2 -> 3" in msg and "segment 1" not in msg
    assert f"{need - limit:.3g} N" in msg and f"{100 * (need - limit) / limit:.0f} %" in msg
    check = info.value.feasibility.checks[1]
    assert check.thrust == pytest.approx(need, rel=1e-4)
    # the same trajectory is fine for rotors without a limit
    assert tr.check(qc.QuadrotorParams(kt_x=0.0, kt_y=0.0, kt_z=0.0)).feasible


def test_too_much_tilt_is_named():
    f = T.figure_eight(period=3.0).feasibility(tilt_max=math.radians(20.0))
    assert not f.feasible
    assert any("tilt" in p and "lap 1" in p for p in f.problems())


@pytest.mark.parametrize("call, err", [
    (lambda: T.waypoints([(0, 0, 1)], speed=1.0), ValueError),
    (lambda: T.waypoints([(0, 0, 1), (1, 0, 1)]), ValueError),
    (lambda: T.waypoints([(0, 0, 1), (1, 0, 1)], speed=1.0, kind="cubic"), ValueError),
    (lambda: T.waypoints([(0, 0, 1), (1, 0)], speed=1.0), ValueError),
    (lambda: T.waypoints([(0, 0, i) for i in range(T.MAX_SEGMENTS + 2)], speed=1.0),
     ValueError),
    (lambda: T.MinimumSnap(0.0, ((0.0, 2.0, 1.0), (1.0, 1.0, 1.0))), ValueError),
    (lambda: T.MinimumSnap(0.0, ((0.0, -1.0, 1.0),)), ValueError),
    (lambda: T.circle(period=0.0), ValueError),
    (lambda: T.circle(laps=0), ValueError),
    (lambda: T.Trajectory(1.0, T.Periodic(), T.Periodic()), TypeError),
])
def test_bad_arguments_are_refused(call, err):
    with pytest.raises(err):
        call()


def test_a_yaw_acceleration_beyond_the_rotors_torque_is_named():
    # hover with yaw = sin(2 pi t): thrust m g is fine for omega_max = 320 rad/s,
    # but the yaw moment U4 = Izz psi'' + kr_z psi' (eq 3.32 at level flight) peaks
    # at w sqrt((Izz w)^2 + kr_z^2); through eq 3.27 rotor 1 needs
    # Omega^2 = m g / (4 Kf) + U4 / (4 Km), beyond omega_max^2, and at the
    # opposite phase a negative Omega^2
    from quadctl.scenarios import Constant

    P = qc.QuadrotorParams(omega_max=320.0)
    tr = T.Trajectory(Constant(0.0), Constant(0.0), Constant(1.0),
                      yaw=T.Periodic(1.0, 1.0), duration=2.0)
    w = 2 * math.pi
    U4 = w * math.hypot(P.Izz * w, P.kr_z)
    hover = P.mass * P.g / (4 * P.Kf)
    f = tr.feasibility(P)
    c = f.checks[0]
    assert c.thrust <= c.thrust_limit and c.tilt == 0.0            # thrust and tilt alone: fine
    assert c.torque[2] == pytest.approx(U4, rel=1e-6)
    assert c.rotor_sq_max == pytest.approx(hover + U4 / (4 * P.Km), rel=1e-6)
    assert c.rotor_sq_min == pytest.approx(hover - U4 / (4 * P.Km), rel=1e-6)
    assert not f.feasible
    need = math.sqrt(hover + U4 / (4 * P.Km))
    msg = " ".join(f.problems())
    assert "whole trajectory" in msg and f"{need - 320.0:.3g} rad/s" in msg
    assert f"{100 * (need - 320.0) / 320.0:.0f} %" in msg and "cannot push" in msg
    # a gentle yaw is fine
    slow = T.Trajectory(Constant(0.0), Constant(0.0), Constant(1.0),
                        yaw=T.Periodic(0.2, 0.2), duration=2.0)
    assert slow.feasibility(P).feasible


def test_the_pitch_moment_is_the_one_of_the_finite_differenced_attitude():
    # a fast small x oscillation: tilt 20 deg and thrust are fine, the pitch
    # acceleration is not.  The attitude theta = atan2(F_x, F_z) computed here
    # from the force, differentiated by central differences, gives
    # l U3 = Iyy theta'' + kr_y theta' (eq 3.32 with phi = psi = 0)
    P = qc.QuadrotorParams(omega_max=320.0, kt_x=0.0, kt_y=0.0, kt_z=0.0)
    tr = T.Trajectory(T.Periodic(0.01, 3.0), T.Constant(0.0), T.Constant(1.0), duration=1.0)
    f = tr.feasibility(P, samples_per_second=2000)
    c = f.checks[0]

    def theta(t):
        a = tr(t, 2)
        return np.arctan2(P.mass * a[:, 0], P.mass * (a[:, 2] + P.g))

    t = np.linspace(0.0, 1.0, 2001)
    h = 1e-4
    d1 = (theta(t + h) - theta(t - h)) / (2 * h)
    d2 = (theta(t + h) - 2 * theta(t) + theta(t - h)) / h**2
    assert c.torque[1] == pytest.approx(np.abs(P.Iyy * d2 + P.kr_y * d1).max(), rel=1e-5)
    # roll: only the gyroscopic moment Jr theta' Omega_r of the unequal rotors
    assert c.torque[2] == 0.0 and 0.0 < c.torque[0] < 0.2 * c.torque[1]
    assert c.thrust <= c.thrust_limit and c.tilt < math.radians(35.0)
    assert not f.feasible and any("rotor" in p for p in f.problems())
