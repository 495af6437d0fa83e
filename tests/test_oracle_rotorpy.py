"""quadctl's exact model against an independent simulator: RotorPy.

RotorPy (Folk, Paulos and Kumar, "RotorPy: A Python-based multirotor
simulator with aerodynamics for education and research", 2023; on the
package index, ``pip install ".[oracle]"``) integrates a quaternion
rigid body with its own wrench model.  Both vector fields are integrated
with the same tight DOP853 tolerances from hover, driven by the same
rotor-speed history: a roll and pitch manoeuvre past 30 degrees of tilt
with a yaw swing, over 2 s.  The airframes are quadctl's presets with their
full inertia tensors (the Crazyflie's products of inertia included); RotorPy
has no rotor gyroscopic term and the presets' ``Jr`` is 0.  The default
model integrates a quaternion too; the Euler-angle chart (``attitude="euler"``)
is checked on the same manoeuvre, and the quaternion on a tumble through the
Euler angles' singular region (past 85 degrees of pitch and 160 of tilt).

RotorPy's quaternion and our ZYX Euler angles are compared as rotations
(the angle of ``R_rotorpy^T R_quadctl``).  Without ``rotorpy`` installed
the module is skipped, unless ``QUADCTL_REQUIRE_ORACLE=1`` (set by CI).
"""

import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import quadctl as qc
from _helpers import rotorpy_params
from quadctl.airframes import Airframe
from quadctl.model import rotation_matrix

if os.environ.get("QUADCTL_REQUIRE_ORACLE") == "1":
    from rotorpy.vehicles.multirotor import Multirotor
else:
    Multirotor = pytest.importorskip("rotorpy.vehicles.multirotor").Multirotor

pytestmark = pytest.mark.oracle

T_END = 2.0
TIMES = np.linspace(0.0, T_END, 201)
TOL = dict(method="DOP853", rtol=1e-12, atol=1e-12)


def _command(af):
    """Rotor speeds over time: hover plus a decaying roll wave, a pitch wave and a
    yaw swing, each made with the layout's own geometry (so the manoeuvre is the
    same kind on any frame)."""
    wh = af.params.hover_speed
    pos = np.array(af.layout.positions)
    spin = np.array(af.layout.spins, dtype=float)

    def cmd(t):
        roll = 0.006 * np.sin(2 * np.pi * 0.9 * t) * np.exp(-0.3 * t)
        pitch = 0.003 * np.sin(2 * np.pi * 0.6 * t + 0.5)
        yaw = 0.04 * np.sin(2 * np.pi * 0.5 * t)
        return wh * np.sqrt(1.02 + 1.4 * (roll * pos[:, 1] - pitch * pos[:, 0]) - yaw * spin)

    return cmd




def _flip_command(af):
    """Rotor speeds of a tumble: one period of a pitch wave strong enough to carry the
    vehicle past 85 degrees of pitch and 160 degrees of tilt, with a roll wave and a yaw
    swing (rotor speeds clipped at 0)."""
    wh = af.params.hover_speed
    pos = np.array(af.layout.positions)
    spin = np.array(af.layout.spins, dtype=float)

    def cmd(t):
        pitch = 0.1 * np.sin(2 * np.pi * t / 0.8) if t < 0.8 else 0.0
        roll = 0.01 * np.sin(2 * np.pi * 1.3 * t)
        yaw = 0.04 * np.sin(2 * np.pi * 0.5 * t)
        return wh * np.sqrt(np.maximum(
            1.0 + 1.4 * (roll * pos[:, 1] - pitch * pos[:, 0]) - yaw * spin, 0.0))

    return cmd


def _fly(preset, aero, lag, wind=(0.0, 0.0, 0.0), attitude="quaternion", flip=False):
    af = Airframe.preset(preset)
    cmd = _flip_command(af) if flip else _command(af)
    wind = np.asarray(wind, dtype=float)
    veh = Multirotor(rotorpy_params(af), aero=aero)
    s0 = np.zeros(20)
    s0[9] = 1.0                          # quaternion (x, y, z, w): level
    s0[13:16] = wind
    s0[16:] = cmd(0.0)

    def f_rotorpy(t, s):
        if not lag:                      # the rotors turn at the commanded speeds
            s = s.copy()
            s[16:] = cmd(t)
        ds = veh._s_dot_fn(t, s, cmd(t))
        if not lag:
            ds[16:] = 0.0
        return ds

    ref = solve_ivp(f_rotorpy, (0.0, T_END), s0, t_eval=TIMES, **TOL)
    model = qc.QuadrotorModel(af, actuation="rotor_speed", fidelity="exact",
                              aerodynamics=aero, motor_lag=lag, attitude=attitude)
    pv = af.params.to_vector()
    d = np.r_[np.zeros(6), wind]
    x0 = model.hover_state(0.0)
    if lag:
        x0[12:16] = cmd(0.0)
    ours = solve_ivp(lambda t, x: np.asarray(model.f_integrated(x, cmd(t), pv, d)).ravel(),
                     (0.0, T_END), model.to_integrated(x0), t_eval=TIMES, **TOL)
    assert ref.success and ours.success
    X = model.to_published(ours.y.T)      # the states of eq 3.25
    pos_err = np.abs(ref.y[0:3].T - X[:, [8, 10, 6]]).max()
    att_err, tilt = 0.0, 0.0
    for k in range(len(TIMES)):
        q = ref.y[6:10, k]
        R_ref = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
        R_ours = np.asarray(rotation_matrix(X[k, 0], X[k, 2], X[k, 4]))
        att_err = max(att_err, np.degrees(Rotation.from_matrix(R_ref.T @ R_ours).magnitude()))
        tilt = max(tilt, np.degrees(np.arccos(np.clip(R_ref[2, 2], -1.0, 1.0))))
    yaw_swing = np.degrees(np.ptp(np.unwrap(X[:, 4])))
    if flip:
        return pos_err, att_err, tilt, np.degrees(np.abs(X[:, 2]).max()), model, ours
    return pos_err, att_err, tilt, yaw_swing


def test_crazyflie_matches_rotorpy_without_aerodynamics():
    pos_err, att_err, tilt, yaw_swing = _fly("crazyflie", aero=False, lag=False)
    assert tilt > 30.0 and yaw_swing > 20.0          # the manoeuvre is a vigorous one
    assert pos_err < 1e-6                            # m
    assert att_err < 1e-5                            # deg


def test_the_euler_angle_chart_matches_rotorpy_too():
    """The same vigorous manoeuvre on attitude="euler" (no point near its singularity)."""
    pos_err, att_err, tilt, _ = _fly("crazyflie", aero=False, lag=False, attitude="euler")
    assert tilt > 30.0 and pos_err < 1e-6 and att_err < 1e-5


def test_a_tumble_through_90_degrees_of_pitch_matches_rotorpy():
    """The quaternion attitude through the Euler angles' singular region: pitch past 85
    degrees, the body turned past 160 degrees from level, yaw swinging; the quaternion
    stays a unit one."""
    pos_err, att_err, tilt, pitch, model, ours = _fly("crazyflie", aero=False, lag=False,
                                                      flip=True)
    assert tilt > 160.0 and pitch > 85.0
    assert pos_err < 1e-6 and att_err < 1e-5
    assert np.abs(np.linalg.norm(ours.y[0:4], axis=0) - 1.0).max() < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["crazyflie", "hummingbird"])
@pytest.mark.parametrize("aero, lag", [(False, True), (True, False), (True, True)])
def test_presets_match_rotorpy_with_lag_and_aerodynamics(preset, aero, lag):
    wind = (1.0, -0.5, 0.2) if aero else (0.0, 0.0, 0.0)
    pos_err, att_err, tilt, _ = _fly(preset, aero=aero, lag=lag, wind=wind)
    assert tilt > 5.0
    assert pos_err < 1e-6
    assert att_err < 1e-5
