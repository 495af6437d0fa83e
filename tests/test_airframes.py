"""Airframes of any geometry: the mixer from the rotor layout, the full inertia
tensor, motor lag, aerodynamics, wind, and open-loop runs from input histories.

Oracles: eqs 3.26-3.29 (the "+" mixer written out), moments summed rotor by
rotor from r x F, Euler's rigid-body equations in numpy, the first-order lag's
closed-form step response, kinematics (z = a t^2 / 2), Galilean invariance of
the air-relative forces, and python-control's ``input_output_response``.
"""

import math

import control as ct
import numpy as np
import pytest

import quadctl as qc
from quadctl.airframes import PRESETS, Airframe, RotorLayout
from quadctl.model import mixer_matrix, priority_rotor_squares
from quadctl.world import ConstantWind

RNG = np.random.default_rng(23)


# -- the mixer follows from the geometry ---------------------------------------------
def test_plus_layout_is_eqs_3_26_to_3_29_exactly():
    Kf, Km = 3.13e-5, 7.5e-7
    M = mixer_matrix(Kf, Km, "+")
    hand = np.array([[Kf, Kf, Kf, Kf], [0, -Kf, 0, Kf], [Kf, 0, -Kf, 0], [Km, -Km, Km, -Km]])
    assert np.array_equal(M, hand)
    Mi = np.linalg.inv(hand)
    eq327 = np.array([[1 / (4 * Kf), 0, 1 / (2 * Kf), 1 / (4 * Km)],
                      [1 / (4 * Kf), -1 / (2 * Kf), 0, -1 / (4 * Km)],
                      [1 / (4 * Kf), 0, -1 / (2 * Kf), 1 / (4 * Km)],
                      [1 / (4 * Kf), 1 / (2 * Kf), 0, -1 / (4 * Km)]])
    from quadctl.model import _mixer_inverse_matrix
    assert np.array_equal(_mixer_inverse_matrix(Kf, Km, "+"), eq327)   # bit for bit
    np.testing.assert_allclose(Mi, eq327, rtol=1e-12)


@pytest.mark.parametrize("layout", ["+", "x", "custom"])
def test_mixer_equals_the_moments_summed_rotor_by_rotor(layout):
    if layout == "custom":
        lay = RotorLayout(positions=((0.9, 1.1), (1.0, -0.8), (-1.2, -0.9), (-0.8, 1.0)),
                          spins=(1, -1, 1, -1), thrust_factors=(1.0, 1.05, 0.97, 1.02),
                          moment_factors=(0.9, 1.1, 1.0, 1.0))
    else:
        lay = RotorLayout.of(layout)
    Kf, Km, l = 2.0e-5, 4.0e-7, 0.2
    w2 = RNG.uniform(1e4, 9e4, 4)
    F = Kf * np.array(lay.thrust_factors) * w2
    Q = Km * np.array(lay.moment_factors) * w2
    r = l * np.c_[np.array(lay.positions), np.zeros(4)]
    tau = sum(np.cross(r[j], [0.0, 0.0, F[j]]) for j in range(4))
    tau[2] = -sum(lay.spins[j] * Q[j] for j in range(4))      # CCW rotor pushed clockwise
    U = mixer_matrix(Kf, Km, lay) @ w2
    np.testing.assert_allclose(U, [F.sum(), tau[0] / l, tau[1] / l, tau[2]], rtol=1e-12)
    from quadctl.model import _mixer_inverse_matrix
    np.testing.assert_allclose(_mixer_inverse_matrix(Kf, Km, lay) @ U, w2, rtol=1e-10)


def test_priority_allocation_on_unequal_rotors_keeps_torques_and_limits():
    import casadi as ca
    lay = RotorLayout.cross().replace(thrust_factors=(1.1, 0.9, 1.0, 1.05))
    Kf, Km, wmax = 3e-5, 7e-7, 320.0
    for _ in range(20):
        U = np.array([RNG.uniform(2, 14), *RNG.uniform(-0.3, 0.3, 2), RNG.uniform(-0.01, 0.01)])
        w2 = np.asarray(ca.evalf(priority_rotor_squares(ca.DM(U), Kf, Km, 0.0, wmax,
                                                        layout=lay))).ravel()
        assert np.all(w2 >= -1e-6) and np.all(w2 <= wmax**2 * (1 + 1e-9))
        from quadctl.model import _mixer_inverse_matrix
        need = _mixer_inverse_matrix(Kf, Km, lay) @ U
        if need.min() >= 0 and need.max() <= wmax**2:          # feasible: unchanged
            np.testing.assert_allclose(w2, need, rtol=1e-9)


def test_layout_validation_names_the_field():
    with pytest.raises(ValueError, match="spins\\[2\\]"):
        RotorLayout(spins=(1, -1, 2, -1))
    with pytest.raises(ValueError, match="singular"):
        RotorLayout(positions=((1, 0), (1, 0), (1, 0), (1, 0)))
    with pytest.raises(ValueError, match="thrust_factors\\[0\\]"):
        RotorLayout(thrust_factors=(0.0, 1, 1, 1))
    with pytest.raises(ValueError, match="layout must be"):
        RotorLayout.of("h")
    with pytest.raises(ValueError, match="contradicts"):
        qc.QuadrotorModel(Airframe.preset("crazyflie"), layout="+")


# -- presets --------------------------------------------------------------------------
def test_presets_state_their_thrust_to_weight_and_sources():
    tw = {n: Airframe.preset(n).params.thrust_to_weight for n in PRESETS}
    assert tw["thesis"] == pytest.approx(2.0, rel=1e-12)
    # Crazyflie: 4 x 2.3e-8 x 2500^2 N against 27 g
    assert tw["crazyflie"] == pytest.approx(4 * 2.3e-8 * 2500**2 / (0.027 * 9.81), rel=1e-12)
    assert tw["hummingbird"] == pytest.approx(4 * 5.57e-6 * 1500**2 / (0.5 * 9.81), rel=1e-12)
    for n in PRESETS:
        a = Airframe.preset(n)
        assert a.source and n in repr(a) and "thrust-to-weight" in a.describe()
    with pytest.raises(ValueError, match="unknown airframe 'cf2'"):
        Airframe.preset("cf2")


def test_from_rotors_recovers_a_cross_preset():
    cf = Airframe.preset("crazyflie")
    p = cf.params
    pos = p.arm_length * np.array(cf.layout.positions)
    a = Airframe.from_rotors(pos, cf.layout.spins, kf=p.Kf, km=p.Km, mass=p.mass,
                             Ixx=p.Ixx, Iyy=p.Iyy, Izz=p.Izz)
    assert a.params.arm_length == pytest.approx(p.arm_length, rel=1e-12)
    np.testing.assert_allclose(np.array(a.layout.positions), np.array(cf.layout.positions),
                               rtol=1e-12)
    with pytest.raises(ValueError, match="positions must be"):
        Airframe.from_rotors(np.zeros((3, 2)), (1, -1, 1), kf=1e-5, km=1e-7)


def test_inertia_tensor_must_be_positive_definite():
    with pytest.raises(ValueError, match="positive definite"):
        qc.QuadrotorParams(Ixy=0.01)


# -- the exact rigid body with the full inertia tensor ----------------------------------
def test_exact_dynamics_solve_eulers_equations_with_products_of_inertia():
    af = Airframe.preset("crazyflie", Jr=1e-8)
    m = qc.QuadrotorModel(af, actuation="rotor_speed", fidelity="exact", motor_lag=False)
    p = af.params
    J = p.inertia
    for _ in range(10):
        x = np.zeros(12)
        x[[0, 2, 4]] = RNG.uniform(-0.7, 0.7, 3)
        x[[1, 3, 5]] = RNG.uniform(-3, 3, 3)
        om = RNG.uniform(1200, 2200, 4)
        xdot = m.rhs(x, om)
        phi, th = x[0], x[2]
        Rt = np.array([[1, 0, -np.sin(th)], [0, np.cos(phi), np.sin(phi) * np.cos(th)],
                       [0, -np.sin(phi), np.cos(phi) * np.cos(th)]])
        w = Rt @ x[[1, 3, 5]]
        # body-rate derivative from the Euler-rate accelerations: w' = Rt eta'' + Rt' eta'
        eps = 1e-7
        x2 = x.copy()
        x2[[0, 2]] += eps * x[[1, 3]]
        Rt2 = np.array([[1, 0, -np.sin(x2[2])], [0, np.cos(x2[0]), np.sin(x2[0]) * np.cos(x2[2])],
                        [0, -np.sin(x2[0]), np.cos(x2[0]) * np.cos(x2[2])]])
        wdot = Rt @ xdot[[1, 3, 5]] + (Rt2 - Rt) / eps @ x[[1, 3, 5]]
        F = p.Kf * om**2
        lay = af.layout
        r = p.arm_length * np.c_[np.array(lay.positions), np.zeros(4)]
        M = sum(np.cross(r[j], [0, 0, F[j]]) for j in range(4))
        M[2] = -sum(lay.spins[j] * p.Km * om[j] ** 2 for j in range(4))
        hr = np.array([0, 0, p.Jr * sum(lay.spins[j] * om[j] for j in range(4))])
        np.testing.assert_allclose(J @ wdot + np.cross(w, J @ w) + np.cross(w, hr), M,
                                   rtol=1e-5, atol=1e-9)


# -- motor lag ----------------------------------------------------------------------------
def test_motor_lag_is_the_first_order_step_response():
    p = qc.QuadrotorParams(tau_m=0.03)
    m = qc.QuadrotorModel(p, actuation="rotor_speed")
    assert m.motor_lag and m.nx == 16 and m.state_names[-1] == "Omega4"
    T = np.linspace(0.0, 0.2, 201)
    w0, w1 = p.hover_speed, p.hover_speed * 1.1
    r = qc.input_response(m, T, np.full((T.size, 4), w1), max_step=1e-4)
    expected = w1 + (w0 - w1) * np.exp(-T / 0.03)
    np.testing.assert_allclose(r.omega[:, 0], expected, rtol=1e-9)


def test_motor_rate_limit_gives_a_ramp():
    p = qc.QuadrotorParams(tau_m=0.01, omega_rate_max=500.0)
    m = qc.QuadrotorModel(p, actuation="rotor_speed")
    T = np.linspace(0.0, 0.05, 51)
    w0 = p.hover_speed
    r = qc.input_response(m, T, np.full((T.size, 4), w0 + 100.0), max_step=1e-4)
    # (cmd - omega)/tau = 1e4 rad/s^2 > 500: the ramp until 0.05 s (25 rad/s of 100)
    np.testing.assert_allclose(r.omega[:, 2], w0 + 500.0 * T, rtol=1e-12)


def test_wrench_level_lag_reads_the_rotor_states():
    p = qc.QuadrotorParams(tau_m=0.05)
    m = qc.QuadrotorModel(p)
    x = m.hover_state(z=1.0)
    assert x[12:16] == pytest.approx(np.full(4, p.hover_speed), rel=1e-12)
    xdot = m.rhs(x, [2 * p.mass * p.g, 0, 0, 0])       # the thrust has not changed yet
    assert xdot[7] == 0.0 and np.all(xdot[12:16] > 0)
    with pytest.raises(ValueError, match="tau_m must be positive"):
        qc.QuadrotorModel(motor_lag=True)
    with pytest.raises(ValueError, match="voltage"):
        qc.QuadrotorModel(p, actuation="voltage", motor_lag=True)


# -- aerodynamics and wind --------------------------------------------------------------
def test_aerodynamic_forces_depend_on_the_air_relative_velocity_only():
    """Galilean invariance: flying at v in still air is flying at rest in a wind -v."""
    af = Airframe.preset("hummingbird")
    m = qc.QuadrotorModel(af, actuation="rotor_speed", fidelity="exact", aerodynamics=True,
                          motor_lag=False)
    om = np.full(4, af.params.hover_speed)
    for _ in range(5):
        x = np.zeros(12)
        x[[0, 2, 4]] = RNG.uniform(-0.5, 0.5, 3)
        x[[1, 3, 5]] = RNG.uniform(-1, 1, 3)
        v = RNG.uniform(-4, 4, 3)                      # dx, dy, dz
        x_moving = x.copy()
        x_moving[[9, 11, 7]] = v
        d_wind = np.r_[np.zeros(6), -v]
        a = m.rhs(x_moving, om)
        b = m.rhs(x, om, d=d_wind)
        idx = [1, 3, 5, 7, 9, 11]                      # the accelerations
        np.testing.assert_allclose(a[idx], b[idx], rtol=1e-12, atol=1e-12)


def test_hover_in_a_steady_wind_feels_the_hand_computed_drag():
    af = Airframe.preset("hummingbird")
    p = af.params
    m = qc.QuadrotorModel(af, actuation="rotor_speed", fidelity="exact", aerodynamics=True,
                          motor_lag=False)
    om = np.full(4, p.hover_speed)
    wind = np.array([3.0, 0.0, 0.0])
    xdot = m.rhs(np.zeros(12), om, d=np.r_[np.zeros(6), wind])
    va = -wind                                          # air-relative, body = inertial here
    H = -4 * p.hover_speed * p.k_d * va[0]              # four rotors' H-force along x
    D = -np.linalg.norm(va) * p.cd_x * va[0]
    lift = 4 * p.k_h * va[0] ** 2                       # translational lift, along z
    assert xdot[9] == pytest.approx((H + D) / p.mass, rel=1e-12)
    assert xdot[7] == pytest.approx(lift / p.mass, rel=1e-9)


def test_wind_needs_aerodynamics_and_is_a_number_of_the_loop():
    sc = qc.Scenario.tilt(0, t_final=0.5).replace(wind=ConstantWind((2.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="aerodynamic"):
        qc.simulate(qc.QuadrotorModel(), qc.PID(), sc)
    af = Airframe.preset("hummingbird")
    m = qc.QuadrotorModel(af, fidelity="exact", aerodynamics=True)
    r2 = qc.simulate(m, qc.PID(), sc)
    r4 = qc.simulate(m, qc.PID(), sc.replace(wind=ConstantWind((4.0, 0.0, 0.0))))
    assert r2["wx"][0] == 2.0 and r4["wx"][0] == 4.0
    assert r4["dx"][-1] > r2["dx"][-1] > 0.0            # blown downwind, more by more wind
    assert sc.structure_key() == sc.replace(wind=ConstantWind((4.0, 0, 0))).structure_key()
    with pytest.raises(TypeError, match="Scenario.wind"):
        qc.Scenario(wind=(1.0, 0.0, 0.0))


# -- open-loop input histories -----------------------------------------------------------
def test_input_response_matches_python_controls_input_output_response():
    m = qc.QuadrotorModel(actuation="rotor_speed", fidelity="exact")
    p = m.params
    T = np.linspace(0.0, 1.0, 201)
    wh = p.hover_speed
    U = wh * (1.0 + 0.01 * np.c_[np.sin(3 * T), -np.sin(2 * T), 0.5 * np.cos(5 * T),
                                 np.sin(T)])
    ours = qc.input_response(m, T, U, x0=m.hover_state(z=2.0), max_step=2.5e-4)
    ref = ct.input_output_response(m.as_iosystem(), T, U.T, X0=m.hover_state(z=2.0),
                                   solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12})
    np.testing.assert_allclose(ours.x, ref.states.T, atol=1e-8)


def test_input_response_zoh_and_free_fall():
    m = qc.QuadrotorModel()
    T = np.linspace(0.0, 0.5, 51)
    r = qc.input_response(m, T, np.zeros(4), x0={"z": 5.0})
    np.testing.assert_allclose(r["z"], 5.0 - 0.5 * 9.81 * T**2, atol=1e-12)
    U = np.zeros((51, 4))
    U[:, 0] = np.where(T < 0.25, 2 * m.params.mass * 9.81, 0.0)
    rz = qc.input_response(m, T, U, interpolation="zoh")
    # held: 2g up minus g for 0.25 s, then free fall
    a1 = 9.81
    v1 = a1 * 0.25
    assert rz["dz"][25] == pytest.approx(v1, rel=1e-12)
    assert rz.controller == "open loop" and rz.saturated.dtype == bool


def test_input_response_rejects_bad_input_first():
    m = qc.QuadrotorModel()
    with pytest.raises(ValueError, match="T must increase"):
        qc.input_response(m, [0.0, 0.2, 0.1], np.zeros(4))
    with pytest.raises(ValueError, match=r"U must have shape \(3, 4\)"):
        qc.input_response(m, [0.0, 0.1, 0.2], np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"U\[1, 0\] \(U1\)"):
        qc.input_response(m, [0.0, 0.1, 0.2], [[0, 0, 0, 0], [math.nan, 0, 0, 0], [0] * 4])
    with pytest.raises(ValueError, match="interpolation"):
        qc.input_response(m, [0.0, 0.1], np.zeros(4), interpolation="cubic")


# -- a default campaign reports its saturation truthfully --------------------------------
def test_default_montecarlo_reports_rotor_saturation_truthfully():
    """The default airframe limits the rotors (thrust-to-weight 2): the APSO PID at
    15 degrees asks for more than they give, so the peak is the limit itself and the
    saturated fraction is not zero; with the thesis's ideal rotors the peak is far above
    it and only the lower limit acts, once."""
    from quadctl.campaigns import Uniform, montecarlo

    sc = qc.Scenario.tilt(15, t_final=2.0)
    model = qc.QuadrotorModel()
    wmax = model.params.omega_max
    assert model.params.thrust_to_weight == pytest.approx(2.0, rel=1e-12)
    mc = montecarlo(model, qc.PID.preset("apso"), sc, n=6, rng=0,
                    params={"mass": Uniform(0.55, 0.65)}, workers=1)
    assert np.all(mc.peak_rotor_speed <= wmax * (1 + 1e-12))
    assert np.all(mc.peak_rotor_speed >= wmax * (1 - 1e-9))         # it reaches the limit
    assert np.all(mc.saturated_fraction > 0.0)
    assert "saturated samples" in str(mc.summary())
    ideal = qc.QuadrotorModel(qc.QuadrotorParams(omega_max=math.inf))
    mi = montecarlo(ideal, qc.PID.preset("apso"), sc, n=6, rng=0,
                    params={"mass": Uniform(0.55, 0.65)}, workers=1)
    # (the first sample asks one rotor for a negative Omega^2: 1 of 2001 samples)
    assert np.all(mi.peak_rotor_speed > 2 * wmax) and np.all(mi.saturated_fraction < 0.002)


# -- the laws with their defaults fly every preset ----------------------------------------
def _fly_eight(preset, law):
    from quadctl.controllers.position import PositionController
    from quadctl.tracking import tracking_metrics

    model = qc.QuadrotorModel(Airframe.preset(preset))     # exact, limited rotors, motor lag
    inner = {"PID": qc.PID, "SlidingMode": qc.SlidingMode,
             "Backstepping": lambda: qc.Backstepping(level="wrench")}[law]()
    tr = qc.figure_eight(2.0, 1.0, 8.0)
    r = qc.simulate(model, PositionController(inner), tr.scenario())
    return model, r, tracking_metrics(r, tr)


def test_the_default_pid_flies_a_crazyflie():
    """qc.PID()'s gains are per unit of acceleration (loop_output="acceleration"), so
    they fly a 27 g airframe with a 72 ms motor lag; the wrench-output reading of eqs
    4.7-4.10, sized for 650 g, does not."""
    model, r, tm = _fly_eight("crazyflie", "PID")
    assert not r.diverged and max(tm.rmse.values()) < 0.02
    assert r.omega.max() <= model.params.omega_max
    from quadctl.controllers.position import PositionController
    from quadctl.tracking import tracking_metrics

    tr = qc.figure_eight(2.0, 1.0, 8.0)
    wrench = qc.simulate(model, PositionController(qc.PID(loop_output="wrench")),
                         tr.scenario())
    # it tumbles (diverged past 90 degrees of tilt) or flies off the path by metres
    assert wrench.diverged or max(tracking_metrics(wrench, tr).rmse.values()) > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("law", ["PID", "SlidingMode", "Backstepping"])
@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_law_flies_the_figure_eight_on_every_preset(preset, law):
    model, r, tm = _fly_eight(preset, law)
    assert not r.diverged
    assert max(tm.rmse.values()) < 0.02                      # m, per axis
    assert r.omega.max() <= model.params.omega_max * (1 + 1e-12)
