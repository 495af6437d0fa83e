"""The geometric law against an independent implementation: RotorPy's SE3Control.

RotorPy 3.0 (Folk, Paulos and Kumar 2023; ``pip install ".[oracle]"``)
implements Lee, Leok and McClamroch's geometric controller in numpy
(``rotorpy.controllers.quadrotor_control.SE3Control``).  At 1000 random
states (positions, velocities, attitudes drawn uniformly on SO(3), so tilts
up to 180 degrees, body rates) and random flat outputs (position, velocity,
acceleration, jerk, snap, yaw, yaw rate), with the same gains and the same
airframe (quadctl's presets turned into RotorPy's ``quad_params``, products
of inertia included), ``Geometric(feedforward="rotorpy")`` gives RotorPy's
``cmd_thrust``, ``cmd_moment`` and ``cmd_motor_speeds``.  The default
``feedforward="flatness"`` gives them too where the reference has no jerk,
snap nor yaw rate (its feedforward is then zero).

Our law reads ZYX Euler angles and Euler rates (the states of eq 3.25);
they are made from RotorPy's quaternion and body rates with scipy
(``as_euler("ZYX")``) and the inverse of eq 3.2 written out here.

Tolerance: ``|ours - RotorPy| <= 1e-9 (|RotorPy| + s)`` per entry, ``s``
the largest magnitude of that quantity over the samples (a relative bound,
with an absolute floor of 1e-9 of the quantity's scale for entries near
zero).  Without ``rotorpy`` the module is skipped, unless
``QUADCTL_REQUIRE_ORACLE=1`` (set by CI).
"""

import os

import casadi as ca
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import quadctl as qc
from _helpers import rotorpy_params
from quadctl.airframes import Airframe
from quadctl.controllers.base import REF_CHANNELS

if os.environ.get("QUADCTL_REQUIRE_ORACLE") == "1":
    from rotorpy.controllers.quadrotor_control import SE3Control
else:
    SE3Control = pytest.importorskip("rotorpy.controllers.quadrotor_control").SE3Control

pytestmark = pytest.mark.oracle

N = 1000
RTOL = 1e-9




def _euler_rates(phi, theta, w):
    """Euler rates of body rates: the inverse of eq 3.2, ``w = R_tau eta'``."""
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    R_tau = np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])
    return np.linalg.solve(R_tau, w)


def _samples(rng, flat=True):
    """Random states (RotorPy's dicts and our state vectors) and flat outputs (RotorPy's
    dicts and our reference matrices)."""
    rot = Rotation.random(N, random_state=rng)
    states, flats, X, R = [], [], np.zeros((N, 12)), np.zeros((N, len(REF_CHANNELS), 5))
    row = {c: REF_CHANNELS.index(c) for c in ("psi", "x", "y", "z")}
    for i in range(N):
        s = {"x": rng.uniform(-2, 2, 3), "v": rng.uniform(-3, 3, 3),
             "q": rot[i].as_quat(), "w": rng.uniform(-5, 5, 3)}
        f = {"x": rng.uniform(-2, 2, 3), "x_dot": rng.uniform(-3, 3, 3),
             "x_ddot": rng.uniform(-5, 5, 3),
             "x_dddot": rng.uniform(-20, 20, 3) if flat else np.zeros(3),
             "x_ddddot": rng.uniform(-50, 50, 3) if flat else np.zeros(3),
             "yaw": rng.uniform(-np.pi, np.pi), "yaw_dot": rng.uniform(-2, 2) if flat else 0.0}
        psi, theta, phi = rot[i].as_euler("ZYX")
        eta_d = _euler_rates(phi, theta, s["w"])
        X[i] = [phi, eta_d[0], theta, eta_d[1], psi, eta_d[2],
                s["x"][2], s["v"][2], s["x"][0], s["v"][0], s["x"][1], s["v"][1]]
        for j, c in enumerate("xyz"):
            R[i, row[c]] = [f["x"][j], f["x_dot"][j], f["x_ddot"][j], f["x_dddot"][j],
                            f["x_ddddot"][j]]
        R[i, row["psi"], :2] = f["yaw"], f["yaw_dot"]
        states.append(s)
        flats.append(f)
    return states, flats, X, R


def _rotorpy_gains(se3, gains):
    """RotorPy's gains set to ours (its kp_att and kd_att broadcast per axis)."""
    se3.kp_pos, se3.kd_pos = gains.axes("kx"), gains.axes("kv")
    se3.kp_att, se3.kd_att = gains.axes("kR"), gains.axes("kOmega")


def _with_rotors(model, X):
    """The states of a model with rotor-speed states (the presets' motor lag): the rotors
    at hover (the law does not read them)."""
    return np.hstack([X, np.full((N, model.nx - X.shape[1]), model.params.hover_speed)])


def _ours(ctrl, model, X, R):
    f = ctrl.function(model).map(N)
    k = ctrl.gains.to_vector()
    p = model.params.to_vector()
    out = f(_with_rotors(model, X).T, np.hstack(list(R)), k, p)
    U = np.asarray(out[0])
    thrust, moment = np.asarray(out[1]).ravel(), np.asarray(out[2]).T
    w2 = np.asarray(model.mixer_inverse.map(N)(U, p)).T          # eq 3.27, not clipped
    return thrust, moment, np.sign(w2) * np.sqrt(np.abs(w2))


def _close(ours, theirs):
    scale = np.abs(theirs).max()
    err = np.abs(ours - theirs)
    assert np.all(err <= RTOL * (np.abs(theirs) + scale)), (err.max(), scale)
    return float((err / (np.abs(theirs) + scale)).max())


def test_the_default_gains_are_rotorpys():
    se3 = SE3Control(rotorpy_params(Airframe.preset("hummingbird")))
    g = qc.GeometricGains()
    np.testing.assert_array_equal(g.axes("kx"), se3.kp_pos)
    np.testing.assert_array_equal(g.axes("kv"), se3.kd_pos)
    np.testing.assert_array_equal(g.axes("kR"), np.full(3, se3.kp_att))
    np.testing.assert_array_equal(g.axes("kOmega"), np.full(3, se3.kd_att))
    assert se3.g == Airframe.preset("hummingbird").params.g


@pytest.mark.parametrize("preset, gains", [
    ("hummingbird", None),
    ("crazyflie", qc.GeometricGains.from_axes(kx=(3.0, 5.0, 9.0), kv=(2.0, 3.5, 6.0),
                                              kR=(250.0, 290.0, 120.0),
                                              kOmega=(40.0, 45.0, 20.0))),
])
def test_the_command_is_rotorpys_at_random_states(preset, gains):
    """Thrust, moment and motor speeds of RotorPy's SE3Control, 1000 samples at once
    (the crazyflie with its products of inertia and gains of its own per axis)."""
    af = Airframe.preset(preset)
    model = qc.QuadrotorModel(af)
    ctrl = qc.Geometric(gains, feedforward="rotorpy")
    se3 = SE3Control(rotorpy_params(af))
    _rotorpy_gains(se3, ctrl.gains)
    rng = np.random.default_rng(23)
    states, flats, X, R = _samples(rng)
    cmds = [se3.update(0.0, s, f) for s, f in zip(states, flats)]
    thrust, moment, speeds = _ours(ctrl, model, X, R)
    tilt = np.degrees(np.arccos(np.clip([Rotation.from_quat(s["q"]).as_matrix()[2, 2]
                                         for s in states], -1, 1)))
    assert tilt.max() > 170.0                       # the samples include upside down
    _close(thrust, np.array([c["cmd_thrust"] for c in cmds]))
    _close(moment, np.array([c["cmd_moment"] for c in cmds]))
    _close(speeds, np.array([c["cmd_motor_speeds"] for c in cmds]))


def test_the_flatness_feedforward_is_rotorpys_without_jerk_snap_and_yaw_rate():
    af = Airframe.preset("hummingbird")
    model = qc.QuadrotorModel(af)
    ctrl = qc.Geometric()
    assert ctrl.feedforward == "flatness"
    se3 = SE3Control(rotorpy_params(af))
    states, flats, X, R = _samples(np.random.default_rng(5), flat=False)
    cmds = [se3.update(0.0, s, f) for s, f in zip(states, flats)]
    thrust, moment, _ = _ours(ctrl, model, X, R)
    _close(thrust, np.array([c["cmd_thrust"] for c in cmds]))
    _close(moment, np.array([c["cmd_moment"] for c in cmds]))


def test_the_desired_attitude_is_rotorpys():
    """cmd_q, RotorPy's R_des as a quaternion, against our R_des (as rotations)."""
    af = Airframe.preset("hummingbird")
    model = qc.QuadrotorModel(af)
    ctrl = qc.Geometric(feedforward="rotorpy")
    se3 = SE3Control(rotorpy_params(af))
    states, flats, X, R = _samples(np.random.default_rng(7))
    out = ctrl.function(model).map(N)(_with_rotors(model, X).T, np.hstack(list(R)), ctrl.gains.to_vector(),
                                      model.params.to_vector())
    Rd = np.asarray(out[5]).T.reshape(N, 3, 3).transpose(0, 2, 1)    # column-major vec
    theirs = np.stack([Rotation.from_quat(se3.update(0.0, s, f)["cmd_q"]).as_matrix()
                       for s, f in zip(states, flats)])
    np.testing.assert_allclose(Rd, theirs, atol=1e-12)
    assert isinstance(out[5], ca.DM)
