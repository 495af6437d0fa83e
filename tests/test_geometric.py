"""The geometric SE(3) law: analytic values, invariances, flights.

The command itself is checked against RotorPy's SE3Control in
tests/test_oracle_se3.py; here against what follows from the equations
(Lee, Leok and McClamroch 2010; Mellinger and Kumar 2011) without our code:
the hover wrench, the attitude error of a known rotation (scipy's rotation
vectors), the invariance of the body-frame command under a yaw rotation of
the whole problem, the flatness feedforward against finite differences of
the desired attitude along a trajectory and against Mellinger and Kumar's
``h_omega``; then a recovery from upside down and a figure-eight.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import quadctl as qc
from quadctl.controllers.base import REF_CHANNELS
from quadctl.controllers.geometric import attitude_error, desired_attitude
from quadctl.tracking import tracking_metrics

ROW = {c: REF_CHANNELS.index(c) for c in REF_CHANNELS}
MODEL = qc.QuadrotorModel()            # exact, quaternion, rotor-limited: Table 3.1
P = MODEL.params


def _state(phi=0.0, theta=0.0, psi=0.0, rates=(0.0, 0.0, 0.0), pos=(0.0, 0.0, 0.0),
           vel=(0.0, 0.0, 0.0)):
    """A state of eq 3.25 from the attitude, its Euler rates, position and velocity."""
    return np.array([phi, rates[0], theta, rates[1], psi, rates[2], pos[2], vel[2],
                     pos[0], vel[0], pos[1], vel[1]])


def _ref(p=None, psi=(0.0, 0.0, 0.0)):
    """A reference matrix from a (3, 5) array of position derivatives and the yaw's."""
    R = np.zeros((len(REF_CHANNELS), 5))
    if p is not None:
        for j, c in enumerate("xyz"):
            R[ROW[c]] = p[j]
    R[ROW["psi"], :3] = psi
    return R


_FUNCTIONS: dict = {}


def _eval(ctrl, x, R, model=MODEL):
    """The law's parts at one sample (its Function built once per structure)."""
    key = (ctrl.structure_key(), id(model))
    if key not in _FUNCTIONS:
        _FUNCTIONS[key] = ctrl.function(model)
    f = _FUNCTIONS[key]
    out = f(x, R, ctrl.gains.to_vector(), model.params.to_vector())
    return {n: np.asarray(v, dtype=float).ravel() for n, v in zip(f.name_out(), out)}


# -- analytic values -------------------------------------------------------------------
@pytest.mark.parametrize("ff", ["flatness", "rotorpy"])
@pytest.mark.parametrize("psi", [0.0, 2.5])
def test_hover_without_error_asks_for_the_weight_and_no_torque(ff, psi):
    pos = (0.3, -1.0, 2.0)
    p = np.zeros((3, 5))
    p[:, 0] = pos
    o = _eval(qc.Geometric(feedforward=ff), _state(psi=psi, pos=pos), _ref(p, (psi, 0, 0)))
    np.testing.assert_allclose(o["U"], [P.mass * P.g, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(o["e_R"], 0, atol=1e-15)


@pytest.mark.parametrize("axis, angle", [(0, 0.4), (0, math.radians(170)), (1, -1.1)])
def test_the_attitude_error_of_a_rotation_about_one_body_axis_is_its_sine(axis, angle):
    """Roll (or pitch) by ``a`` from level, hover reference: R_d = I, e_R = sin(a) on that
    axis, the thrust the weight projected on the body axis (m g cos a) and the torque
    J (-kR e_R) (no rates): U2 = -Ixx kR sin(a) / l."""
    ctrl = qc.Geometric()
    x = _state(phi=angle) if axis == 0 else _state(theta=angle)
    o = _eval(ctrl, x, _ref())
    e = np.zeros(3)
    e[axis] = math.sin(angle)
    np.testing.assert_allclose(o["e_R"], e, atol=1e-15)
    np.testing.assert_allclose(o["R_des"], np.eye(3).ravel(), atol=1e-15)
    assert o["thrust"][0] == pytest.approx(P.mass * P.g * math.cos(angle), rel=1e-14)
    inertia = (P.Ixx, P.Iyy)[axis]
    assert o["U"][1 + axis] == pytest.approx(-inertia * 310.0 * math.sin(angle) / P.arm_length,
                                             rel=1e-12)


def test_the_attitude_error_is_sin_angle_times_axis_and_zero_only_at_r_des():
    """e_R(R_d exp(a n^), R_d) = sin(a) n for random R_d, axes n and angles a in (0, pi):
    so it vanishes at a = 0 only (and at a = pi, the known blind spot of this error)."""
    import casadi as ca

    rng = np.random.default_rng(1)
    Rd = Rotation.random(200, random_state=rng)
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    a = rng.uniform(1e-3, math.pi - 1e-3, 200)
    Ra, Rb = ca.SX.sym("R", 3, 3), ca.SX.sym("Rd", 3, 3)
    f = ca.Function("e", [Ra, Rb], [attitude_error(Ra, Rb)])
    for i in range(200):
        Rdi = Rd[i].as_matrix()
        R = Rdi @ Rotation.from_rotvec(a[i] * n[i]).as_matrix()
        np.testing.assert_allclose(np.asarray(f(R, Rdi)).ravel(), math.sin(a[i]) * n[i],
                                   atol=1e-14)
        assert np.abs(np.asarray(f(Rdi, Rdi))).max() == 0.0


def _rotz(b):
    return np.array([[math.cos(b), -math.sin(b), 0], [math.sin(b), math.cos(b), 0], [0, 0, 1]])


@pytest.mark.parametrize("ff", ["flatness", "rotorpy"])
def test_a_yaw_rotation_of_the_whole_problem_leaves_thrust_and_body_torques(ff):
    """Turn positions, velocities, the reference's position derivatives about z by b and
    add b to both yaws: the Euler rates (R_tau depends on roll and pitch only) and the
    body-frame command are unchanged (the default gains are equal on x and y)."""
    rng = np.random.default_rng(3)
    ctrl = qc.Geometric(feedforward=ff)
    for _ in range(50):
        phi, theta, psi = rng.uniform(-1.4, 1.4, 3)
        rates, pos, vel = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        p = rng.uniform(-3, 3, (3, 5))
        psi_r = (rng.uniform(-3, 3), rng.uniform(-1, 1), rng.uniform(-1, 1))
        b = rng.uniform(-math.pi, math.pi)
        Q = _rotz(b)
        o1 = _eval(ctrl, _state(phi, theta, psi, rates, pos, vel), _ref(p, psi_r))
        o2 = _eval(ctrl, _state(phi, theta, psi + b, rates, Q @ pos, Q @ vel),
                   _ref(Q @ p, (psi_r[0] + b, psi_r[1], psi_r[2])))
        np.testing.assert_allclose(o2["U"], o1["U"], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(o2["e_R"], o1["e_R"], atol=1e-12)


# -- the flatness feedforward ------------------------------------------------------------
def test_the_feedforward_is_the_angular_velocity_and_acceleration_of_the_flat_attitude():
    """On a figure-eight with a turning yaw, the vehicle on the reference: R_des is the flat
    attitude R_f(t), and omega_d, alpha_d are its inertial angular velocity and
    acceleration: central differences of R_f and of omega_d in time."""
    tr = qc.figure_eight(2.0, 1.0, 4.0, warmup=1.0)
    yaw = qc.Sine(0.8, 0.3)
    ctrl = qc.Geometric()
    f = ctrl.function(MODEL)
    k, pv = ctrl.gains.to_vector(), P.to_vector()

    def at(t):
        p = np.stack([tr(t, order=o) for o in range(5)], axis=1)        # (3, 5)
        psi = [float(yaw(t, order=o)) for o in range(3)]
        x = _state(psi=psi[0], pos=p[:, 0], vel=p[:, 1])
        out = dict(zip(f.name_out(), f(x, _ref(p, psi), k, pv)))
        Rd = np.asarray(out["R_des"]).reshape(3, 3).T
        return Rd, np.asarray(out["omega_d"]).ravel(), np.asarray(out["alpha_d"]).ravel()

    h = 1e-4
    biggest = 0.0
    for t in np.linspace(1.2, 4.8, 10):
        Rd, w, a = at(t)
        (Rm, wm, _), (Rp, wp, _) = at(t - h), at(t + h)
        W = (Rp - Rm) / (2 * h) @ Rd.T                     # R_f' R_f^T = omega^
        np.testing.assert_allclose(W, -W.T, atol=1e-7)
        np.testing.assert_allclose(w, [W[2, 1], W[0, 2], W[1, 0]], atol=1e-7)
        np.testing.assert_allclose(a, (wp - wm) / (2 * h), atol=1e-6)
        biggest = max(biggest, np.abs(w).max(), np.abs(a).max())
    assert biggest > 0.5                                  # a vigorous attitude motion


def test_the_feedforward_is_mellinger_and_kumars_h_omega():
    """Omega_f . b1 = -h . b2 and Omega_f . b2 = h . b1 with h = (m / u1)(j - (b3 . j) b3),
    u1 = |m (a + g e3)| (Mellinger and Kumar 2011, eq 7), at random flat outputs."""
    rng = np.random.default_rng(11)
    ctrl = qc.Geometric()
    for _ in range(100):
        p = rng.uniform(-4, 4, (3, 5))
        psi = (rng.uniform(-3, 3), rng.uniform(-2, 2), rng.uniform(-2, 2))
        o = _eval(ctrl, _state(pos=p[:, 0], vel=p[:, 1]), _ref(p, psi))   # on the reference
        F = P.mass * (p[:, 2] + [0, 0, P.g])
        u1 = np.linalg.norm(F)
        Rd = o["R_des"].reshape(3, 3).T
        b1, b2, b3 = Rd.T
        np.testing.assert_allclose(b3, F / u1, atol=1e-14)
        jerk = p[:, 3]
        hw = P.mass / u1 * (jerk - (b3 @ jerk) * b3)
        Om = Rd.T @ o["omega_d"]                         # body axes of R_f
        assert Om[0] == pytest.approx(-hw @ b2, rel=1e-10, abs=1e-12)
        assert Om[1] == pytest.approx(hw @ b1, rel=1e-10, abs=1e-12)


def test_without_jerk_snap_and_yaw_rate_the_two_feedforwards_agree():
    rng = np.random.default_rng(2)
    for _ in range(20):
        p = rng.uniform(-3, 3, (3, 5))
        p[:, 3:] = 0.0
        x = _state(*rng.uniform(-1.4, 1.4, 3), rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 3),
                   rng.uniform(-1, 1, 3))
        a = _eval(qc.Geometric(), x, _ref(p, (0.7, 0.0, 0.0)))
        b = _eval(qc.Geometric(feedforward="rotorpy"), x, _ref(p, (0.7, 0.0, 0.0)))
        np.testing.assert_array_equal(a["omega_d"], 0.0)
        np.testing.assert_allclose(a["U"], b["U"], rtol=1e-13, atol=1e-13)


def test_desired_attitude_points_b3_along_the_force_and_b1_towards_the_yaw():
    import casadi as ca

    rng = np.random.default_rng(4)
    for _ in range(20):
        F, psi = rng.normal(size=3), rng.uniform(-3, 3)
        Rd = np.asarray(ca.evalf(desired_attitude(ca.DM(F), psi)))
        np.testing.assert_allclose(Rd.T @ Rd, np.eye(3), atol=1e-14)
        assert np.linalg.det(Rd) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(Rd[:, 2], F / np.linalg.norm(F), atol=1e-14)
        # b1 lies in the plane of c1 and b3 (b2 is normal to c1)
        assert Rd[:, 1] @ [math.cos(psi), math.sin(psi), 0.0] == pytest.approx(0.0, abs=1e-14)


# -- input checks ------------------------------------------------------------------------
def test_bad_gains_and_options_are_refused_naming_them():
    with pytest.raises(ValueError, match=r"GeometricGains.kR_y must be nonnegative, got -3.0"):
        qc.GeometricGains(kR_y=-3.0)
    with pytest.raises(ValueError, match=r"kx_z must be nonnegative, got -1.0"):
        qc.GeometricGains.from_axes(kx=(1.0, 2.0, -1.0))
    with pytest.raises(ValueError, match=r"kOmega must be a number or 3 numbers .* shape \(2, 2\)"):
        qc.GeometricGains.from_axes(kOmega=np.ones((2, 2)))
    with pytest.raises(ValueError, match="kv_x must be finite"):
        qc.GeometricGains(kv_x=math.inf)
    with pytest.raises(TypeError, match="kx_x must be a real number"):
        qc.GeometricGains(kx_x="6.5")
    with pytest.raises(ValueError, match="feedforward must be one of"):
        qc.Geometric(feedforward="lee")
    with pytest.raises(ValueError, match="term must be one of"):
        qc.GeometricGains().axes("kp")
    assert qc.Geometric({"kR_z": 100.0}).gains.kR_z == 100.0


def test_the_feedforward_is_part_of_the_structure_and_the_gains_are_not():
    a, b = qc.Geometric(), qc.Geometric({"kx_x": 1.0})
    assert a.structure_key() == b.structure_key()
    assert a.structure_key() != qc.Geometric(feedforward="rotorpy").structure_key()


# -- flights -----------------------------------------------------------------------------
def _tilt_deg(q):
    return np.degrees(np.arccos(np.clip(1 - 2 * (q[:, 1]**2 + q[:, 2]**2), -1.0, 1.0)))


def test_it_recovers_from_170_degrees_of_roll():
    """Upside down but for 10 degrees, at rest, on the exact quaternion model (its rotors
    limited to thrust-to-weight 2) with the tilt rule lifted.  The model's allocation is
    the attitude-priority one: the law asks for a negative thrust (m g cos 170 deg) with
    its righting torque, and the default clipping allocation would then clip every
    rotor to zero (no torque at all, the vehicle falls as it is; asserted below).

    Tolerance: upright (tilt < 1 deg) within 1.5 s, then the position loop returns from
    the fall (metres off); once the rotors leave saturation (about 2 s) its slowest pole
    is -2 1/s (s^2 + 4 s + 6.5 for kx = 6.5, kv = 4), so a 3 m excursion is below 0.2 mm
    by 7 s; allowed over the last second: 5 mm and 0.5 deg."""
    x0 = _state(phi=math.radians(170.0), pos=(0.0, 0.0, 3.0))
    sc = qc.Scenario(x0={"z": 3.0}, references={"z": 3.0}, t_final=8.0,
                     bounds={"phi": math.inf, "theta": math.inf})
    model = qc.QuadrotorModel(allocation="priority")
    r = qc.simulate_batch(model, qc.Geometric(), sc, x0=[x0])[0]
    assert not r.diverged
    tilt = _tilt_deg(r.quaternion)
    assert tilt[0] == pytest.approx(170.0, abs=1e-9)
    assert r.t[np.argmax(tilt < 1.0)] < 1.5
    last = r.t >= 7.0
    err = np.stack([r[c][last] - v for c, v in (("x", 0.0), ("y", 0.0), ("z", 3.0))])
    assert np.abs(err).max() < 5e-3 and tilt[last].max() < 0.5
    assert np.abs(r.x[last][:, [1, 3, 5]]).max() < 0.05
    # the clipping allocation applies none of the command: every rotor at zero
    clipped = qc.simulate_batch(MODEL, qc.Geometric(), sc.replace(t_final=0.5), x0=[x0])[0]
    assert np.all(clipped.omega == 0.0) and _tilt_deg(clipped.quaternion)[-1] == \
        pytest.approx(170.0, abs=1e-9)


def test_its_saturation_aware_form_recovers_from_170_degrees_on_the_default_model():
    """``Geometric(saturation="priority")`` on the default model (clipping allocation):
    the law hands on the wrench of attitude priority itself, so it must fly the 170 degree
    recovery of the test above as the priority-allocation model flies the plain law (the
    same feasible wrench, reached by the model's allocation instead of the law: equal to
    rounding), and recover by the same tolerances."""
    x0 = _state(phi=math.radians(170.0), pos=(0.0, 0.0, 3.0))
    sc = qc.Scenario(x0={"z": 3.0}, references={"z": 3.0}, t_final=8.0,
                     bounds={"phi": math.inf, "theta": math.inf})
    r = qc.simulate_batch(MODEL, qc.Geometric(saturation="priority"), sc, x0=[x0])[0]
    ref = qc.simulate_batch(qc.QuadrotorModel(allocation="priority"), qc.Geometric(), sc,
                            x0=[x0])[0]
    assert not r.diverged
    np.testing.assert_allclose(r.x, ref.x, rtol=0, atol=1e-6)
    tilt = _tilt_deg(r.quaternion)
    assert r.t[np.argmax(tilt < 1.0)] < 1.5
    last = r.t >= 7.0
    err = np.stack([r[c][last] - v for c, v in (("x", 0.0), ("y", 0.0), ("z", 3.0))])
    assert np.abs(err).max() < 5e-3 and tilt[last].max() < 0.5
    assert r.omega.max() <= P.omega_max


def test_saturation_option_is_checked_and_keyed():
    with pytest.raises(ValueError, match="saturation"):
        qc.Geometric(saturation="clip")
    a = qc.Geometric(saturation="priority")
    assert a.structure_key() != qc.Geometric().structure_key()
    assert "saturation='priority'" in repr(a) and "saturation" not in repr(qc.Geometric())


def test_it_flies_the_figure_eight_on_the_rotor_limited_model():
    """2 m x 1 m in 8 s from hover, on the default model (exact, rotor-limited, with the
    rotors' gyroscopic term the law does not know).  With the flatness feedforward the
    reference is the vehicle's exact motion but for that term: RMSE below 0.1 mm per
    axis; RotorPy's feedforward (no desired angular velocity) lags by centimetres."""
    tr = qc.figure_eight(2.0, 1.0, 8.0)
    sc = tr.scenario()
    r = qc.simulate(MODEL, qc.Geometric(), sc)
    assert not r.diverged and r.omega.max() <= P.omega_max
    rmse = tracking_metrics(r, tr).rmse
    assert max(rmse.values()) < 1e-4, rmse
    lag = tracking_metrics(qc.simulate(MODEL, qc.Geometric(feedforward="rotorpy"), sc), tr)
    assert max(lag.rmse.values()) > 100 * max(rmse.values())


def test_it_runs_in_batches_and_as_generated_c(tmp_path):
    """simulate_batch over two gain sets, and the C of codegen gives the law's command."""
    tr = qc.figure_eight(2.0, 1.0, 8.0)
    sc = tr.scenario(t_final=2.0)
    ctrl = qc.Geometric()
    soft = ctrl.gains.replace(kx_x=3.0, kx_y=3.0)
    runs = qc.simulate_batch(MODEL, ctrl, sc, gains=[ctrl.gains, soft])
    one = qc.simulate(MODEL, ctrl.with_gains(soft), sc)
    np.testing.assert_allclose(runs[1].x, one.x, rtol=0, atol=1e-12)
    code = qc.codegen(ctrl, tmp_path, name="se3")
    step = code.load()
    f = ctrl.law_function(MODEL, states=False)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = _state(*rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 3),
                   rng.uniform(-1, 1, 3))
        R = _ref(rng.uniform(-2, 2, (3, 5)), tuple(rng.uniform(-1, 1, 3)))
        u, _ = step(x, np.zeros(0), R)
        want = np.asarray(f(x, R, ctrl.gains.to_vector(), P.to_vector())).ravel()
        np.testing.assert_allclose(u, want, rtol=1e-12, atol=1e-12)
