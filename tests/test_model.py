"""The symbolic model against chapter 3's equations and hand calculations."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import quadctl as qc
from quadctl.thesis.scenarios import thesis_model
from quadctl.model import mixer_matrix, rotation_matrix


def _eq_3_27(Kf, Km):
    """The inverse mixer as eq 3.27 prints it."""
    a, b, c = 1 / (4 * Kf), 1 / (2 * Kf), 1 / (4 * Km)
    return np.array([[a, 0, b, c], [a, -b, 0, -c], [a, 0, -b, c], [a, b, 0, -c]])

P = qc.QuadrotorParams()
RNG = np.random.default_rng(0)


def random_state(rng, n=12, angle=0.6, rate=3.0):
    x = rng.uniform(-1, 1, n) * np.r_[[angle, rate] * 3, [5.0, 2.0] * 3][:n]
    return x


@pytest.mark.parametrize("actuation", ["wrench", "rotor_speed", "voltage"])
@pytest.mark.parametrize("fidelity", ["thesis", "exact"])
def test_hover_is_equilibrium(actuation, fidelity):
    m = qc.QuadrotorModel(actuation=actuation, fidelity=fidelity)
    xdot = m.rhs(m.hover_state(z=3.0), m.hover_input())
    assert np.max(np.abs(xdot)) < 1e-12


def test_free_fall():
    m = qc.QuadrotorModel()
    xdot = m.rhs(m.hover_state(), np.zeros(4))
    assert xdot[7] == pytest.approx(-P.g, abs=1e-15)
    assert np.all(xdot[[1, 3, 5, 9, 11]] == 0)


def test_pure_roll_and_yaw_torque():
    m = qc.QuadrotorModel()
    U2, U4 = 0.3, 0.01
    x = m.hover_state()
    xdot = m.rhs(x, [P.mass * P.g, U2, 0, 0])
    assert xdot[1] == pytest.approx(P.arm_length * U2 / P.Ixx, rel=1e-12)
    xdot = m.rhs(x, [P.mass * P.g, 0, 0, U4])
    assert xdot[5] == pytest.approx(U4 / P.Izz, rel=1e-12)
    xdot = m.rhs(x, [P.mass * P.g, 0, 0.2, 0])
    assert xdot[3] == pytest.approx(P.arm_length * 0.2 / P.Iyy, rel=1e-12)


def test_rotational_coupling_matches_eqs_3_33_to_3_35():
    """Eqs 3.33-3.35 with the gyroscopic sign of eq 3.32 (eq 3.34 prints -Jr/Iyy)."""
    m = thesis_model()
    Ixx, Iyy, Izz, Jr, l = P.Ixx, P.Iyy, P.Izz, P.Jr, P.arm_length
    for _ in range(50):
        x = random_state(RNG)
        U = np.array([P.mass * P.g, 0, 0, 0]) + RNG.uniform(-0.5, 0.5, 4) * [4, 1, 1, 0.02]
        w2 = _eq_3_27(P.Kf, P.Km) @ U
        assert np.all(w2 > 0)
        Om = np.sqrt(w2)
        Or = -Om[0] + Om[1] - Om[2] + Om[3]
        dphi, dth, dpsi = x[1], x[3], x[5]
        phidd = l / Ixx * U[1] - Jr / Ixx * dth * Or + Iyy / Ixx * dpsi * dth - Izz / Ixx * dth * dpsi
        thdd = l / Iyy * U[2] + Jr / Iyy * dphi * Or + Izz / Iyy * dphi * dpsi - Ixx / Iyy * dpsi * dphi
        psidd = U[3] / Izz + Ixx / Izz * dth * dphi - Iyy / Izz * dphi * dth
        xdot = m.rhs(x, U)
        np.testing.assert_allclose(xdot[[1, 3, 5]], [phidd, thdd, psidd], rtol=1e-12, atol=1e-12)


def test_translational_matches_rotation_matrix():
    """r'' = (U1/m) R e3 - g e3 with R of eq 3.1 (z up)."""
    m = qc.QuadrotorModel()
    for _ in range(50):
        x = random_state(RNG)
        U = np.array([P.mass * P.g * 1.2, 0.01, -0.02, 0.001])
        R = rotation_matrix(x[0], x[2], x[4])
        acc = U[0] / P.mass * R[:, 2] - np.array([0, 0, P.g])
        xdot = m.rhs(x, U)
        np.testing.assert_allclose(xdot[[9, 11, 7]], acc, rtol=1e-12, atol=1e-12)


def test_rotation_matrix_is_orthonormal():
    for _ in range(20):
        R = rotation_matrix(*RNG.uniform(-3, 3, 3))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0)


def test_exact_fidelity_reduces_to_thesis_for_small_motion():
    """Near hover the two forms differ by O(angles, rates): the gap shrinks linearly."""
    a = qc.QuadrotorModel(fidelity="thesis")
    b = qc.QuadrotorModel(fidelity="exact")
    x1 = random_state(RNG)
    U = np.array([P.mass * P.g, 0.1, -0.1, 0.003])
    gaps = [np.abs(a.rhs(x1 * eps, U) - b.rhs(x1 * eps, U))[[1, 3, 5]].max()
            for eps in (1e-2, 1e-3, 1e-4)]
    assert gaps[1] / gaps[0] < 0.15 and gaps[2] / gaps[1] < 0.15
    assert gaps[2] < 1e-3


def test_exact_fidelity_is_rigid_body():
    """Exact form: J w' + w x J w + w x (0,0,Jr Or) = M with w = R_tau eta'."""
    m = qc.QuadrotorModel(fidelity="exact")
    J = np.diag([P.Ixx, P.Iyy, P.Izz])
    for _ in range(20):
        x = random_state(RNG)
        U = np.array([7.0, 0.1, -0.1, 0.003])
        Om = np.sqrt(_eq_3_27(P.Kf, P.Km) @ U)
        Or = -Om[0] + Om[1] - Om[2] + Om[3]
        phi, th = x[0], x[2]

        def Rt(phi, th):
            return np.array([[1, 0, -np.sin(th)], [0, np.cos(phi), np.sin(phi) * np.cos(th)],
                             [0, -np.sin(phi), np.cos(phi) * np.cos(th)]])

        eta_d = x[[1, 3, 5]]
        xdot = m.rhs(x, U)
        eta_dd = xdot[[1, 3, 5]]
        w = Rt(phi, th) @ eta_d
        h = 1e-6  # central difference of R_tau along the flow
        Rdot = (Rt(phi + h * eta_d[0], th + h * eta_d[1]) - Rt(phi - h * eta_d[0], th - h * eta_d[1])) / (2 * h)
        wdot = Rt(phi, th) @ eta_dd + Rdot @ eta_d
        M = np.array([P.arm_length * U[1], P.arm_length * U[2], U[3]])
        lhs = J @ wdot + np.cross(w, J @ w) + np.cross(w, [0, 0, P.Jr * Or])
        np.testing.assert_allclose(lhs, M, rtol=1e-6, atol=1e-8)


_MODEL = qc.QuadrotorModel()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1e6), min_size=4, max_size=4))
def test_mixer_roundtrip(w2):
    M = mixer_matrix(P.Kf, P.Km)
    Minv = _eq_3_27(P.Kf, P.Km)
    w2 = np.array(w2)
    U = M @ w2
    np.testing.assert_allclose(Minv @ U, w2, rtol=1e-12, atol=1e-12 * max(1.0, w2.max()))
    m = _MODEL   # built once, not once per example
    np.testing.assert_allclose(np.asarray(m.mixer(w2, P.to_vector())).ravel(), U, rtol=1e-12,
                               atol=1e-15 * max(1.0, w2.max()))
    np.testing.assert_allclose(np.asarray(m.mixer_inverse(U, P.to_vector())).ravel(), w2,
                               rtol=1e-12, atol=1e-12 * max(1.0, w2.max()))


def test_mixer_inverse_is_eq_3_27():
    np.testing.assert_allclose(_eq_3_27(P.Kf, P.Km) @ mixer_matrix(P.Kf, P.Km),
                               np.eye(4), atol=1e-12)
    m = qc.QuadrotorModel()
    U = np.array([7.0, 0.1, -0.2, 0.003])
    np.testing.assert_allclose(np.asarray(m.mixer_inverse(U, P.to_vector())).ravel(),
                               _eq_3_27(P.Kf, P.Km) @ U, rtol=1e-12)


def test_rotor_speeds_are_the_clipped_inverse_mixer():
    m = qc.QuadrotorModel()
    p = P.replace(omega_min=100.0, omega_max=300.0)
    for U in ([P.mass * P.g, 0, 0, 0], [7.0, 0.3, -0.2, 0.002], [1.0, 2.0, 0, 0],
              [40.0, 0, 0, 0]):
        w2 = _eq_3_27(P.Kf, P.Km) @ np.asarray(U, float)
        expected = np.sqrt(np.clip(w2, 100.0**2, 300.0**2))
        np.testing.assert_allclose(m.rotor_speeds(U, p.to_vector()), expected, rtol=1e-12)
        sym = m.rotor_speeds(m.u, m.p)                       # the same map, symbolically
        f = __import__("casadi").Function("w", [m.u, m.p], [sym])
        np.testing.assert_allclose(np.asarray(f(U, p.to_vector())).ravel(), expected,
                                   rtol=1e-12)


def test_adapt_command_levels():
    """wrench -> rotor speeds (clipped inverse mixer) -> steady-state voltage of eq 3.24."""
    import casadi as ca

    U = np.array([7.0, 0.05, -0.05, 0.001])
    om = np.sqrt(_eq_3_27(P.Kf, P.Km) @ U)
    rs = qc.QuadrotorModel(actuation="rotor_speed")
    np.testing.assert_allclose(np.asarray(ca.DM(rs.adapt_command(U, "wrench", P.to_vector())))
                               .ravel(), om, rtol=1e-12)
    mv = qc.QuadrotorModel(actuation="voltage")
    # eq 3.24 at rest: 0 = -Ks/Jr - Kmot^2/(Rmot Jr) Om - Kr Om^2/Jr + Kmot/(Rmot Jr) v
    v_expected = (P.Ks + P.Kmot**2 / P.Rmot * om + P.Kr_motor * om**2) * P.Rmot / P.Kmot
    v = np.asarray(ca.DM(mv.adapt_command(U, "wrench", P.to_vector()))).ravel()
    np.testing.assert_allclose(v, v_expected, rtol=1e-12)
    assert mv.adapt_command(m_u := ca.SX.sym("v", 4), "voltage", mv.p) is m_u
    with pytest.raises(ValueError, match="'rotor_speed' output .*actuation='wrench'"):
        qc.QuadrotorModel().adapt_command(U, "rotor_speed", P.to_vector())
    with pytest.raises(ValueError, match="output must be one of"):
        rs.adapt_command(U, "thrust", P.to_vector())


def test_jacobians_are_cached_and_match_finite_differences():
    m = qc.QuadrotorModel()
    J = m.jacobians
    assert J is m.jacobians and J.name() == "jacobians"
    assert J.name_in() == ["x", "u", "p", "d"] and J.name_out() == ["A", "B", "Bd"]
    x = random_state(RNG)
    u = np.array([7.0, 0.05, -0.05, 0.001])
    d = np.r_[RNG.uniform(-0.1, 0.1, 6), 0.0, 0.0, 0.0]
    A, B, Bd = (np.asarray(M) for M in J(x, u, P.to_vector(), d))
    h = 1e-6
    for M, n, shift in ((A, 12, lambda e: (x + e, u, d)), (B, 4, lambda e: (x, u + e, d)),
                        (Bd, 9, lambda e: (x, u, d + e))):
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            fp = m.rhs(*shift(e)[:2], d=shift(e)[2])
            fm = m.rhs(*shift(-e)[:2], d=shift(-e)[2])
            np.testing.assert_allclose(M[:, j], (fp - fm) / (2 * h), rtol=1e-6, atol=1e-6)


def test_infeasible_wrench_is_clipped_and_flagged():
    m = qc.QuadrotorModel()
    x = m.hover_state()
    U_cmd = np.array([P.mass * P.g, 5.0, 0, 0])  # needs Omega_2^2 < 0
    U, om, sat = (np.asarray(v).ravel() for v in m.actuator(x, U_cmd, P.to_vector()))
    assert sat[1] == 1.0 and np.all(np.isfinite(U)) and np.all(om >= 0)
    assert om[1] == 0.0
    ideal = qc.QuadrotorModel(ideal_actuators=True)
    U2, om2, sat2 = (np.asarray(v).ravel() for v in ideal.actuator(x, U_cmd, P.to_vector()))
    np.testing.assert_allclose(U2, U_cmd)
    assert sat2[1] == 1.0 and om2[1] < 0


def test_speed_limit_clips():
    p = P.replace(omega_max=250.0)
    m = qc.QuadrotorModel(actuation="rotor_speed")
    U, om, sat = (np.asarray(v).ravel() for v in m.actuator(np.zeros(12), [300, 200, 100, 260],
                                                            p.to_vector()))
    np.testing.assert_allclose(om, [250, 200, 100, 250])
    np.testing.assert_array_equal(sat, [1, 0, 0, 1])


def test_voltage_motor_law_eq_3_24():
    m = qc.QuadrotorModel(actuation="voltage")
    r0, r1, r2, r3 = P.motor_coefficients
    x = m.hover_state()
    x[12:16] = [200, 210, 220, 230]
    v = np.array([5.0, 5.5, 6.0, 6.5])
    xdot = m.rhs(x, v)
    np.testing.assert_allclose(xdot[12:16], -r0 - r1 * x[12:16] - r2 * x[12:16] ** 2 + r3 * v,
                               rtol=1e-12)


def test_parameters_are_symbolic_inputs():
    """A mass change needs no rebuild: the same Function, other p."""
    m = qc.QuadrotorModel()
    light = P.replace(mass=0.55)
    xdot = m.rhs(m.hover_state(), [P.mass * P.g, 0, 0, 0], params=light)
    assert xdot[7] == pytest.approx(P.mass * P.g / 0.55 - P.g, rel=1e-12)


def test_disturbance_inputs():
    m = qc.QuadrotorModel()
    xdot = m.rhs(m.hover_state(), m.hover_input(), d=[0.65, 0, -1.3, 0.075, 0, 0.013])
    assert xdot[9] == pytest.approx(1.0) and xdot[7] == pytest.approx(-2.0)
    assert xdot[1] == pytest.approx(10.0) and xdot[5] == pytest.approx(1.0)


def test_bad_model_options():
    with pytest.raises(ValueError, match="actuation"):
        qc.QuadrotorModel(actuation="thrust")
    with pytest.raises(ValueError, match="fidelity"):
        qc.QuadrotorModel(fidelity="approx")
    with pytest.raises(ValueError, match="ideal_actuators"):
        qc.QuadrotorModel(actuation="rotor_speed", ideal_actuators=True)
    with pytest.raises(TypeError, match="params"):
        qc.QuadrotorModel(params={"mass": 1})


def test_priority_allocation_keeps_torques():
    m = qc.QuadrotorModel(allocation="priority")
    pv = P.replace(omega_max=320.0).to_vector()
    x = m.hover_state()
    # a roll torque that needs Omega_2^2 < 0 at this thrust: torques kept, thrust raised
    U_cmd = np.array([P.mass * P.g, 4.0, 0.0, 0.0])
    pv400 = P.replace(omega_max=400.0).to_vector()
    U, om, sat = (np.asarray(v).ravel() for v in m.actuator(x, U_cmd, pv400))
    np.testing.assert_allclose(U[1:], U_cmd[1:], atol=1e-9)
    # the collective rises just enough for Omega_2 = 0: U1 = 4 Kf (U2 / 2 Kf)
    assert U[0] == pytest.approx(2 * U_cmd[1], rel=1e-9) and sat[1] == 1.0
    assert om[1] == pytest.approx(0.0, abs=1e-6) and np.all(om <= 400.0 + 1e-9)
    # near the top: thrust lowered so the torque still fits
    U_cmd = np.array([4 * P.Kf * 315.0**2, 0.5, 0.0, 0.0])
    U, om, _ = (np.asarray(v).ravel() for v in m.actuator(x, U_cmd, pv))
    np.testing.assert_allclose(U[1], 0.5, rtol=1e-9)
    assert U[0] < U_cmd[0] and om.max() <= 320.0 + 1e-9
    # torques beyond the rotors' range are scaled down together (direction kept)
    U_cmd = np.array([P.mass * P.g, 10.0, 5.0, 0.0])
    U, _, _ = (np.asarray(v).ravel() for v in m.actuator(x, U_cmd, pv))
    assert U[1] / U[2] == pytest.approx(2.0, rel=1e-9) and U[1] < 10.0
    # a feasible command is applied unchanged
    U_cmd = np.array([P.mass * P.g, 0.01, -0.01, 0.001])
    U, _, sat = (np.asarray(v).ravel() for v in m.actuator(x, U_cmd, pv))
    np.testing.assert_allclose(U, U_cmd, rtol=1e-12, atol=1e-15)
    assert not sat.any()
    with pytest.raises(ValueError, match="allocation"):
        qc.QuadrotorModel(allocation="priority", ideal_actuators=True)


def test_voltage_level_limits_are_the_supply_range():
    """At the voltage level, omega_max is the speed the motor reaches in steady state
    at the highest voltage: commands above it are clipped (and flagged)."""
    p = P.replace(omega_max=300.0)
    m = qc.QuadrotorModel(actuation="voltage")
    r0, r1, r2, r3 = p.motor_coefficients
    v_max = (r0 + r1 * 300 + r2 * 300**2) / r3
    x = m.hover_state()
    x[12:16] = 300.0
    xdot = m.rhs(x, [2 * v_max, v_max, 0.5 * v_max, v_max], params=p)
    np.testing.assert_allclose(xdot[[12, 13]], 0.0, atol=1e-9)  # held at 300 rad/s
    assert xdot[14] < 0
    U, om, sat = (np.asarray(v).ravel() for v in m.actuator(x, [2 * v_max, v_max, 1, 1],
                                                            p.to_vector()))
    assert sat.tolist() == [1.0, 0.0, 0.0, 0.0]
