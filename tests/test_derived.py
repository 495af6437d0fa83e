"""The public base for derived laws, checked with a law written on top of it.

The law is the one of the user guide's "Your own law" page: feedback
linearization of roll, pitch, yaw and altitude,
``u = g^-1 (v - f)``, ``v = y_d'' + kd e' + kp e``.  It is checked against
things outside the code:

* the hand-derived command of the thesis-fidelity model (eq 3.32 solved for
  U2, and eq 3.40 z-up for U1) at random states and parameters;
* the closed loop: with the law, each channel's error obeys
  ``e'' + kd e' + kp e = 0``, so a roll recovery is the analytic
  second-order response (to RK4 accuracy);
* the contract every derived law shares (the affine split, the guard,
  the named expression, ``Controller.as_iosystem`` against ``qc.simulate``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl.controllers import DerivedLaw, gain
from quadctl.controllers.base import RefView
from quadctl.controllers.derived import channel_dynamics
from quadctl.thesis.scenarios import THESIS_PARAMS, thesis_model  # the thesis's model: the oracle here is its equations

DEG = math.pi / 180


# ---------------------------------------------------------------------------
# the law of the tutorial
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class FLGains(qc.Gains):
    """Natural dynamics ``e'' + kd e' + kp e = 0`` of each channel."""

    roll_kp: float = gain(16.0, "roll stiffness [1/s^2]")
    roll_kd: float = gain(8.0, "roll damping [1/s]")
    pitch_kp: float = gain(16.0, "pitch stiffness [1/s^2]")
    pitch_kd: float = gain(8.0, "pitch damping [1/s]")
    yaw_kp: float = gain(9.0, "yaw stiffness [1/s^2]")
    yaw_kd: float = gain(6.0, "yaw damping [1/s]")
    altitude_kp: float = gain(4.0, "altitude stiffness [1/s^2]")
    altitude_kd: float = gain(4.0, "altitude damping [1/s]")


class FeedbackLinearizing(DerivedLaw):
    """``u = g^-1 (y_d'' + kd e' + kp e - f)`` on every channel."""

    gains_type = FLGains

    def derive(self, model, x, R, k, p, omega_r=None):
        K = FLGains.symbols(k)
        e, v = [], []
        for c in self.law_channels:
            ei, dei, ydd = self.tracking_error(x, R, c)
            e.append(ei)
            v.append(ydd + K[f"{c.name}_kd"] * dei + K[f"{c.name}_kp"] * ei)
        U, parts = self.solve_wrench(model, x, p, ca.vertcat(*v), omega_r)
        return U, dict(parts, e=ca.vertcat(*e))


def _random_params(rng):
    P = THESIS_PARAMS
    scale = {n: rng.uniform(0.8, 1.2) for n in ("mass", "Ixx", "Iyy", "Izz", "arm_length", "Jr")}
    v = {n: getattr(P, n) * s for n, s in scale.items()}
    v["Izz"] = min(v["Izz"], v["Ixx"] + v["Iyy"])   # a rigid body (the triangle inequality)
    return P.replace(**v,
                     kr_x=rng.uniform(0, 1e-3), kr_y=rng.uniform(0, 1e-3),
                     kr_z=rng.uniform(0, 1e-3), kt_z=rng.uniform(0, 0.2))


# ---------------------------------------------------------------------------
# the derived expression is the hand-derived one
# ---------------------------------------------------------------------------
def test_command_matches_the_hand_derived_linearizing_law():
    law = FeedbackLinearizing()
    f = law.function(model=thesis_model())   # Omega_r measured: the free input
    g = law.gains
    rng = np.random.default_rng(7)
    for _ in range(20):
        P = _random_params(rng)
        x = np.zeros(12)
        x[:8] = rng.uniform(-0.6, 0.6, 8)
        x[6] += 3.0
        R = rng.uniform(-1.0, 1.0, (6, RefView.ORDERS))
        Or = rng.uniform(-50.0, 50.0)
        U = np.asarray(f(x, R, g.to_vector(), P.to_vector(), Or)).ravel()
        phi, dphi, theta, dtheta, psi, dpsi, z, dz = x[:8]

        def v(row, y, dy, kp, kd):
            return R[row, 2] + kd * (R[row, 1] - dy) + kp * (R[row, 0] - y)

        # eq 3.32 (thesis fidelity) solved for the moments, l U2, l U3, U4
        v_phi = v(0, phi, dphi, g.roll_kp, g.roll_kd)
        U2 = P.Ixx / P.arm_length * (v_phi - (P.Iyy - P.Izz) / P.Ixx * dtheta * dpsi
                                     + P.Jr / P.Ixx * dtheta * Or + P.kr_x * dphi / P.Ixx)
        v_theta = v(1, theta, dtheta, g.pitch_kp, g.pitch_kd)
        U3 = P.Iyy / P.arm_length * (v_theta - (P.Izz - P.Ixx) / P.Iyy * dphi * dpsi
                                     - P.Jr / P.Iyy * dphi * Or + P.kr_y * dtheta / P.Iyy)
        v_psi = v(2, psi, dpsi, g.yaw_kp, g.yaw_kd)
        U4 = P.Izz * (v_psi - (P.Ixx - P.Iyy) / P.Izz * dphi * dtheta + P.kr_z * dpsi / P.Izz)
        # z up: z'' = U1 cos(phi) cos(theta) / m - g - kt_z z' / m
        v_z = v(3, z, dz, g.altitude_kp, g.altitude_kd)
        U1 = P.mass * (v_z + P.g + P.kt_z * dz / P.mass) / (math.cos(phi) * math.cos(theta))
        np.testing.assert_allclose(U, [U1, U2, U3, U4], rtol=1e-10, atol=1e-12)


def test_expression_latex_and_describe_come_from_the_base():
    law = FeedbackLinearizing()
    e = law.expression("roll")
    names = {str(s) for s in ca.symvar(e)}
    assert {"Ixx", "l", "dphi", "phi_d", "roll_kp", "Omega_r"} <= names
    assert "U2" in law.describe()
    assert r"\frac" in law.latex("roll") or "/" in law.latex("roll")
    with pytest.raises(ValueError, match="unknown channel"):
        law.expression("x")
    with pytest.raises(TypeError, match="no Lyapunov function"):
        law.lyapunov(np.zeros(12))


# ---------------------------------------------------------------------------
# closed loop: the error dynamics are linear
# ---------------------------------------------------------------------------
def _second_order(t, e0, kp, kd):
    """Solution of e'' + kd e' + kp e = 0 with e(0) = e0, e'(0) = 0."""
    disc = kd * kd - 4 * kp
    if abs(disc) < 1e-12:                       # critically damped
        a = -kd / 2
        return e0 * (1 - a * t) * np.exp(a * t)
    r1 = (-kd + np.sqrt(complex(disc))) / 2
    r2 = (-kd - np.sqrt(complex(disc))) / 2
    c1 = -r2 * e0 / (r1 - r2)
    c2 = r1 * e0 / (r1 - r2)
    return np.real(c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t))


@pytest.mark.parametrize("kp, kd", [(16.0, 8.0), (25.0, 4.0)])
def test_roll_recovery_is_the_analytic_second_order_response(kp, kd):
    law = FeedbackLinearizing(gains={"roll_kp": kp, "roll_kd": kd})
    sc = qc.Scenario(x0={"phi": 15 * DEG, "z": 3.0}, references={"phi": 0.0, "z": 3.0},
                     t_final=3.0)
    r = qc.simulate(thesis_model(ideal_actuators=True), law, sc)
    expected = -_second_order(r.t, -15 * DEG, kp, kd)      # e = 0 - phi
    np.testing.assert_allclose(r["phi"], expected, atol=1e-7)
    # the other channels are decoupled: they stay where they started
    assert np.max(np.abs(r["theta"])) < 1e-7
    assert np.max(np.abs(r["z"] - 3.0)) < 1e-7


def test_altitude_step_is_the_analytic_response():
    law = FeedbackLinearizing()
    sc = qc.Scenario(x0={"z": 3.0}, references={"z": 4.0}, t_final=4.0)
    r = qc.simulate(thesis_model(), law, sc)
    g = law.gains
    expected = 4.0 + _second_order(r.t, -1.0, g.altitude_kp, g.altitude_kd)
    np.testing.assert_allclose(r["z"], expected, atol=1e-7)
    info = qc.stepinfo(r["z"], r.t, yinit=3.0, yfinal=4.0)
    assert info.Overshoot < 1e-3                          # critically damped: none
    # rise time of 1 - (1 + wt) e^-wt, w = 2 rad/s, from 10 % to 90 %: 1.67895 s
    assert info.RiseTime == pytest.approx(1.67895, abs=2e-3)


# ---------------------------------------------------------------------------
# the toolkit
# ---------------------------------------------------------------------------
def test_affine_split_is_that_of_eq_3_32():
    m = thesis_model()
    F, G, Or = channel_dynamics(m, m.x, m.p)
    p = m.params
    fun = ca.Function("split", [m.x, m.p, Or], [F, G])
    x = np.zeros(12)
    x[1], x[3], x[5] = 0.3, -0.2, 0.5
    Fv, Gv = (np.asarray(a) for a in fun(x, p.to_vector(), 10.0))
    np.testing.assert_allclose(np.diag(Gv), [p.arm_length / p.Ixx, p.arm_length / p.Iyy,
                                             1 / p.Izz, 1 / p.mass])
    assert np.allclose(Gv - np.diag(np.diag(Gv)), 0.0)
    a1 = (p.Iyy - p.Izz) / p.Ixx
    np.testing.assert_allclose(Fv[0, 0], a1 * (-0.2) * 0.5 - p.Jr / p.Ixx * (-0.2) * 10.0)
    np.testing.assert_allclose(Fv[3, 0], -p.g)


def test_tilt_guard_bounds_the_altitude_gain():
    law = FeedbackLinearizing()
    f = law.function()
    x = np.zeros(12)
    x[0], x[6] = 89.9 * DEG, 3.0
    R = np.zeros((6, RefView.ORDERS))
    R[3, 0] = 3.0
    U1 = float(np.asarray(f(x, R, law.gains.to_vector(), THESIS_PARAMS.to_vector(),
                            0.0)).ravel()[0])
    P = THESIS_PARAMS
    assert U1 == pytest.approx(P.mass * P.g / 0.2, rel=1e-12)


def test_options_are_validated():
    with pytest.raises(ValueError, match="omega_r_iterations"):
        FeedbackLinearizing(omega_r_iterations=-1)
    with pytest.raises(ValueError, match="tilt_guard"):
        FeedbackLinearizing(tilt_guard=0.0)
    with pytest.raises(TypeError, match="model"):
        FeedbackLinearizing(model="quad")
    a, b = FeedbackLinearizing(), FeedbackLinearizing(tilt_guard=0.5)
    assert a.structure_key() != b.structure_key()


def test_model_adapt_command_and_rotor_speeds():
    """A wrench at hover maps to the hover speed and to the steady-state
    voltage of eq 3.24 at that speed."""
    P = THESIS_PARAMS
    hover = [P.mass * P.g, 0.0, 0.0, 0.0]
    rs = thesis_model(actuation="rotor_speed")
    np.testing.assert_allclose(rs.rotor_speeds(hover, P.to_vector()), P.hover_speed)
    om = np.asarray(ca.DM(rs.adapt_command(hover, "wrench", P.to_vector()))).ravel()
    np.testing.assert_allclose(om, P.hover_speed)
    mv = thesis_model(actuation="voltage")
    v = np.asarray(ca.DM(mv.adapt_command(hover, "wrench", P.to_vector()))).ravel()
    np.testing.assert_allclose(v, mv.hover_input(), rtol=1e-12)
    with pytest.raises(ValueError, match="'voltage' output .*actuation='wrench'"):
        thesis_model().adapt_command(hover, "voltage", P.to_vector())


# ---------------------------------------------------------------------------
# Controller.as_iosystem: a quadctl law in a python-control interconnection
# ---------------------------------------------------------------------------
# gains whose fastest mode (about 200 1/s) RK4 at 1 ms resolves well
@pytest.mark.parametrize("law", [qc.PID.preset("trial_and_error"), FeedbackLinearizing()],
                         ids=["pid", "fl"])
def test_as_iosystem_interconnected_matches_simulate(law):
    ct = pytest.importorskip("control")
    m = thesis_model(ideal_actuators=True)
    plant = m.as_iosystem()
    ctrl = law.as_iosystem(m)
    refs = [n for n in ctrl.input_labels if n.startswith("ref_")]
    loop = ct.interconnect([plant, ctrl], inputs=refs, outputs=list(m.state_names),
                           connections=None)
    sc = qc.Scenario(x0={"phi": 10 * DEG, "theta": -5 * DEG, "z": 3.0},
                     references={"z": 3.5, "psi": 0.1}, t_final=1.0)
    r = qc.simulate(m, law, sc)
    R = np.zeros(len(refs))                  # constant references: values, zero derivatives
    R[:r.references.shape[1]] = r.references[0]
    x0 = np.r_[r.x[0], np.zeros(law.n_states)]
    resp = ct.input_output_response(loop, r.t, np.tile(R[:, None], (1, r.t.size)), x0,
                                    solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    np.testing.assert_allclose(resp.outputs.T, r.x, atol=1e-4)
