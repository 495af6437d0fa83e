"""Tests for quadctl.controllers.adaptive (adaptive backstepping, integral sliding mode).

Oracles from outside the code under test: the Lyapunov identities
``V' = -sum (a1 z1^2 + a2 z2^2)`` and ``V' = -sum (k1 s sw(s) + k2 s^2)``
evaluated on the model's own vector field (the plant, with its mass and
disturbances, not the law's belief); the linear error system of the
altitude channel worked by hand and solved by python-control; the
closed-form steady state of the plain sliding mode's boundary layer; the
bounds the projection promises; Wilson intervals of Monte-Carlo campaigns
(the settings of the report's beyond section).
"""

from __future__ import annotations

import warnings

import casadi as ca
import control
import numpy as np
import pytest

import quadctl as qc
from quadctl.campaigns import montecarlo
from quadctl.controllers.adaptive import (AdaptiveBackstepping, AdaptiveBacksteppingGains,
                                          IntegralSlidingMode, IntegralSMCGains, project)
from quadctl.scenarios import Disturbance, Scenario, Sine
from quadctl.thesis.beyond import UNCERTAINTY
from quadctl.thesis.scenarios import THESIS_PARAMS, study_scenario, thesis_model

DRAG = dict(kt_x=0.2, kt_y=0.2, kt_z=0.3, kr_x=0.01, kr_y=0.01, kr_z=0.02)
_RPM = 2 * np.pi / 60
CRAZYFLIE = THESIS_PARAMS.replace(   # Luis & Le Ny, arXiv:1608.05786 (as test_backstepping.py)
    mass=0.027, Ixx=1.395e-5, Iyy=1.436e-5, Izz=2.173e-5, arm_length=0.046, Jr=1.27e-7,
    Kf=3.1582e-10 / _RPM**2, Km=7.9379e-12 / _RPM**2, Kr_motor=7.9379e-12 / _RPM**2)


def _model(variant):
    params = {"drag": THESIS_PARAMS.replace(**DRAG), "crazyflie": CRAZYFLIE}.get(variant,
                                                                                   THESIS_PARAMS)
    return thesis_model(params, fidelity="exact" if variant == "exact" else "thesis")


def _random_point(rng, model):
    x = model.hover_state(3.0)
    x[:12] += rng.uniform(-0.5, 0.5, 12)
    R = rng.uniform(-1.0, 1.0, (6, 5))
    R[3, 0] += 4.0
    omega = model.params.hover_speed * rng.uniform(0.7, 1.3, 4)
    return x, R, omega


# ---------------------------------------------------------------------------
# adaptive backstepping: the Lyapunov derivative, symbolically
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["thesis", "exact", "drag", "crazyflie"])
def test_adaptive_lyapunov_identity_on_the_plant(variant):
    """With the adaptation laws the cross terms cancel: V' = -sum (a1 z1^2 + a2
    z2^2) along the plant's vector field (mass and constant force and torques
    unknown to the law), exactly up to round-off, for the thesis and exact
    fidelities, drag and another airframe (estimates inside the inner box,
    where no projection acts)."""
    model = _model(variant)
    ab = AdaptiveBackstepping(model)
    f = ab.lyapunov_function()
    P = model.params
    rng = np.random.default_rng(7)
    weight, torque = P.mass * P.g, P.arm_length * P.mass * P.g
    res, scale = [], []
    for _ in range(100):
        x, R, omega = _random_point(rng, model)
        xc = [rng.uniform(-0.35, 0.35), rng.uniform(-0.2, 0.2) * weight,
              *rng.uniform(-0.07, 0.07, 3) * torque]
        m = P.mass * rng.uniform(0.7, 1.3)
        d = [rng.uniform(-0.2, 0.2) * weight, *rng.uniform(-0.07, 0.07, 3) * torque]
        V, dV, bound = (float(v) for v in f(x, xc, R, ab.gains.to_vector(), P.to_vector(),
                                            m, d, omega))
        assert bound < 0 < V
        res.append(dV - bound)
        scale.append(abs(bound))
    res = np.abs(res)
    assert res.max() < 1e-11 * max(1.0, max(scale)), res.max()


def test_adaptive_lyapunov_residual_simplifies_on_the_altitude_channel():
    """The altitude channel on its own (level attitude, constant reference,
    numbers for the gains and parameters): V' - bound as one expression of
    z, z', the two estimates and the plant's mass, passed through CasADi's
    simplify.  That does not fold it to a structural zero (the projection's
    comparisons and the tilt guard's fmax stay in it), so it is evaluated at
    random points: round-off, ~1e-12 relative to the terms that cancel."""
    model = thesis_model()
    ab = AdaptiveBackstepping(model)
    f = ab.lyapunov_function()
    x, xc, R, k, pc, m, d, om = (ca.SX.sym(n, *f.size_in(i)) for i, n in
                                 enumerate(f.name_in()))
    V, dV, bound = f(x, xc, R, k, pc, m, d, om)
    z, dz, rho, fh = ca.SX.sym("z"), ca.SX.sym("dz"), ca.SX.sym("rho"), ca.SX.sym("fh")
    xs = ca.vertcat(ca.SX.zeros(6), z, dz, ca.SX.zeros(4))
    Rs = ca.SX.zeros(6, 5)
    Rs[3, 0] = 4.0
    res, bound = ca.substitute([dV - bound, bound], [ca.vertcat(x, ca.vec(R), xc, d, om, k, pc)],
                               [ca.vertcat(xs, ca.vec(Rs), rho, fh, 0, 0, 0, ca.SX.zeros(4),
                                   ca.SX.zeros(4), ab.gains.to_vector(),
                                   model.params.to_vector())])
    res = ca.simplify(res)
    g = ca.Function("res", [z, dz, rho, fh, m], [res, bound])
    rng = np.random.default_rng(1)
    for _ in range(200):
        args = (rng.uniform(2, 6), rng.uniform(-2, 2), rng.uniform(-0.35, 0.35),
                rng.uniform(-1, 1), rng.uniform(0.5, 0.8))
        r, b = (float(v) for v in g(*args))
        assert abs(r) < 1e-12 * max(1.0, abs(b))


def test_projection_only_removes_terms_from_v_dot():
    """Where the projection acts (estimates in the layer near a bound, updates
    pointing out), V' <= -sum (a1 z1^2 + a2 z2^2) still holds (KKK 1995,
    Appendix E), for a plant whose values lie in the inner box."""
    model = thesis_model()
    ab = AdaptiveBackstepping(model)
    G = ab.gains
    f = ab.lyapunov_function()
    P = model.params
    weight, torque = P.mass * P.g, P.arm_length * P.mass * P.g
    rng = np.random.default_rng(3)
    active = 0
    for _ in range(200):
        x, R, omega = _random_point(rng, model)
        side = rng.choice([-1.0, 1.0], 5)
        edge = rng.uniform(0.0, 1.0, 5)                   # how deep into the layer
        eps = G.projection_layer
        xc = [side[0] * (0.5 - eps * edge[0]),
              side[1] * (G.force_max - 2 * eps * G.force_max * edge[1]) * weight,
              *(side[2:] * (G.torque_max - 2 * eps * G.torque_max * edge[2:]) * torque)]
        m = P.mass * rng.uniform(0.65, 1.35)
        d = [rng.uniform(-0.2, 0.2) * weight, *rng.uniform(-0.07, 0.07, 3) * torque]
        V, dV, bound = (float(v) for v in f(x, xc, R, G.to_vector(), P.to_vector(), m, d,
                                            omega))
        assert dV <= bound + 1e-9 * max(1.0, abs(bound))
        active += dV < bound - 1e-6
    assert active > 50            # the projection did act, and only ever helped


def test_project_is_the_smooth_box_projection():
    t, r = ca.SX.sym("t"), ca.SX.sym("r")
    f = ca.Function("p", [t, r], [project(t, r, 0.0, 1.0, 0.1)])
    # inside: unchanged; in the layer, outward: scaled by 1 - (t - 0.9)/0.1; inward: unchanged
    assert float(f(0.5, 3.0)) == 3.0
    assert float(f(0.97, 3.0)) == pytest.approx(3.0 * 0.3)
    assert float(f(0.97, -3.0)) == -3.0
    assert float(f(0.02, -3.0)) == pytest.approx(-3.0 * 0.2)
    assert float(f(1.0, 3.0)) == pytest.approx(0.0, abs=1e-12)
    assert float(f(0.0, -3.0)) == pytest.approx(0.0, abs=1e-12)


def test_projection_keeps_the_estimates_within_their_bounds():
    """A persistent downward force of 8 N (more than the force bound, 0.3 m0 g
    = 1.9 N, and the mass bound, 0.5 m0 g = 3.2 N, can explain together)
    drives the force and mass estimates to their bounds; they never leave them."""
    model = thesis_model()
    ab = AdaptiveBackstepping(gains=dict(gamma_force=2.0))
    G, P = ab.gains, model.params
    sc = Scenario.tilt(15, t_final=20.0, disturbances=[Disturbance("fz", -8.0)])
    r = qc.simulate(model, ab, sc)
    rho, fz = 1 + r["mass_error"], r["force_z"]
    fmax = G.force_max * P.mass * P.g
    assert rho.max() <= G.mass_max + 1e-12 and rho.min() >= G.mass_min - 1e-12
    assert np.abs(fz).max() <= fmax * (1 + 1e-12)
    assert np.abs(r.xc[:, 2:]).max() <= G.torque_max * P.arm_length * P.mass * P.g
    # both reached the layer next to their bounds: the projection held them
    layer_m = G.projection_layer * (G.mass_max - G.mass_min)
    assert rho[-1] > G.mass_max - layer_m and fz[-1] < -fmax * (1 - 2 * G.projection_layer)


def test_torque_estimate_converges_to_a_constant_roll_torque():
    """A constant roll torque of 0.01 N m (the thesis's plant and mass
    otherwise): plain backstepping holds a roll offset, the adaptive law
    levels the vehicle and its roll-torque estimate ends at the torque (at rest
    z1 = z2 = 0 leaves D tau~ = 0, D = 1/Ixx invertible: the only solution)."""
    model = thesis_model()
    sc = Scenario.tilt(15, t_final=25.0, disturbances=[Disturbance("tx", 0.01)])
    plain = qc.simulate(model, qc.Backstepping(level="wrench"), sc)
    adaptive = qc.simulate(model, AdaptiveBackstepping(), sc)
    # the plain law's rest point, worked by hand: z2 = a1 z1 at rest, so it asks
    # for phi'' = (1 + a1 a2) z1 and the torque adds tau / Ixx: z1 = -tau / (Ixx (1 + a1 a2))
    g, P = qc.BacksteppingGains(), model.params
    z1 = -0.01 / P.Ixx / (1 + g.a1_phi * g.a2_phi)
    assert plain["phi"][-1] == pytest.approx(-z1, rel=1e-3)          # phi = phi_d - z1
    # the roll error system z1, z2, tau~ has s^3 + 3 s^2 + 4 s + 1 (a1 = 1, a2 = 2,
    # gamma_roll = 1): slowest pole -0.32 rad/s, e^(-0.32 * 25) = 3e-4 of the start
    assert abs(adaptive["phi"][-1]) < 1e-3 < abs(plain["phi"][-1])
    assert adaptive["torque_x"][-1] == pytest.approx(0.01, rel=2e-2)


# ---------------------------------------------------------------------------
# a hand-worked case: the altitude channel's linear error system
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("gamma_force", [0.0, 4.0])
def test_altitude_error_system_matches_python_control(gamma_force):
    """Level flight, constant reference, mass adaptation off (gamma_mass = 0) and
    the plant at 0.55 kg while the law believes 0.65 kg: with z1 = z_d - z,
    z2 = a3 z1 - z', the law's algebra gives the *linear* error system

        z1' = -a3 z1 + z2
        z2' = -z1 - a4 z2 - (m~/m) (g + (1 - a3^2) z1 + (a3 + a4) z2) + f_hat/m
        f_hat' = -gamma_force m0 z2

    (m~ = m0 - m, worked out by hand from the module docstring).  Its step
    response from python-control equals the simulated altitude; with the
    force estimate on, the error goes to zero and f_hat to m~ g."""
    model = thesis_model()
    m0, m, g = 0.65, 0.55, model.params.g
    ab = AdaptiveBackstepping(gains=dict(gamma_mass=0.0, gamma_force=gamma_force))
    a3, a4 = ab.gains.a3_z, ab.gains.a4_z
    sc = Scenario(x0={"z": 3.0}, references={"z": 4.0}, t_final=20.0,
                  params=model.params.replace(mass=m))
    r = qc.simulate(model, ab, sc)
    mt = m0 - m
    A = np.array([[-a3, 1.0, 0.0],
                  [-1.0 - mt / m * (1 - a3**2), -a4 - mt / m * (a3 + a4), 1.0 / m],
                  [0.0, -gamma_force * m0, 0.0]])
    B = np.array([[0.0], [-mt * g / m], [0.0]])
    sys = control.ss(A, B, np.eye(3), np.zeros((3, 1)))
    resp = control.forced_response(sys, T=r.t, U=np.ones_like(r.t), X0=[1.0, a3, 0.0])
    z1 = resp.outputs[0]
    np.testing.assert_allclose(r["z"], 4.0 - z1, atol=1e-8)
    np.testing.assert_allclose(r.xc[:, 1], resp.outputs[2], atol=1e-7)
    if gamma_force:    # slowest pole -0.35 rad/s: e^(-0.35 * 20) = 1e-3
        assert np.linalg.eigvals(A).real.max() < 0
        assert abs(r["z"][-1] - 4.0) < 2e-3
        assert r.xc[-1, 1] == pytest.approx(mt * g, rel=1e-2)
    else:       # no adaptation: the offset of the steady state of the same system
        xss = np.linalg.solve(A[:2, :2], -B[:2, 0])
        assert r["z"][-1] == pytest.approx(4.0 - xss[0], abs=1e-5)
        assert abs(xss[0]) > 0.1


def test_mass_estimate_converges_on_an_exciting_trajectory():
    """A 0.55 kg plant, the law believing 0.65 kg: on an altitude sinusoid
    (0.5 m, 0.5 Hz) the mass estimate ends within 2 % of the plant's (and the
    force estimate near the plant's zero), where at hover it could not tell a
    mass error from a vertical force."""
    model = thesis_model()
    sc = Scenario(x0={"z": 3.0}, references={"z": Sine(0.5, 0.5, offset=3.0)}, t_final=20.0,
                  params=model.params.replace(mass=0.55))
    r = qc.simulate(model, AdaptiveBackstepping(), sc)
    m_hat = (1 + r["mass_error"]) * 0.65
    late = r.t >= 15.0
    assert np.abs(m_hat[late] / 0.55 - 1).max() < 0.02
    assert abs(m_hat[0] / 0.55 - 1) > 0.15                  # it started 18 % off


# ---------------------------------------------------------------------------
# Monte Carlo: the beyond section's campaign (thesis model, unlimited rotors)
# ---------------------------------------------------------------------------
def _campaign(ctrl, n, seed=2019):
    # the settings of quadctl.thesis.beyond: thesis_model() (rotor speeds unlimited,
    # each rotor at least 0), the 15-degree scenario of 15 s, mass 550-650 g and a
    # rigid-body inertia +-10 %
    return montecarlo(thesis_model(), ctrl, study_scenario(15), n, params=UNCERTAINTY,
                      rng=seed, metrics=(), rotor=False, workers=1)


@pytest.mark.slow       # 3 s: two campaigns of compiled loops of their own
def test_montecarlo_adaptive_against_plain_backstepping_small():
    adaptive = _campaign(AdaptiveBackstepping(), 16)
    plain = _campaign(qc.Backstepping(level="wrench"), 16)
    integral = _campaign(IntegralSlidingMode(), 16)
    np.testing.assert_array_equal(adaptive.samples["mass"], plain.samples["mass"])  # same draws
    assert adaptive.success_rate == 1.0 and plain.success_rate <= 0.25
    assert integral.success_rate == 1.0


@pytest.mark.slow
def test_montecarlo_adaptive_backstepping_200_samples():
    """At least 99 % of 200 plants recover (plain backstepping: a few %, with
    its altitude offset); the 95 % Wilson intervals do not overlap."""
    adaptive = _campaign(AdaptiveBackstepping(), 200)
    plain = _campaign(qc.Backstepping(level="wrench"), 200)
    assert adaptive.success_rate >= 0.99
    assert plain.confidence_interval(0.95)[1] < adaptive.confidence_interval(0.95)[0]
    z = thesis_model().state_names.index("z")
    assert np.median(np.abs(adaptive.final_state[:, z] - 4.0)) < 0.005
    assert np.median(np.abs(plain.final_state[:, z] - 4.0)) > 0.1


# ---------------------------------------------------------------------------
# integral sliding mode
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["thesis", "exact", "drag"])
def test_integral_smc_reaching_law_on_the_plant(variant):
    """V = sum s^2/2 has V' = -sum (k1 s sw(s) + k2 s^2) along the plant's
    vector field with zeta' = e (the law's states), for each fidelity."""
    model = _model(variant)
    ism = IntegralSlidingMode(model)
    f = ism.lyapunov_function()
    rng = np.random.default_rng(5)
    for _ in range(100):
        x, R, omega = _random_point(rng, model)
        V, dV, bound = (float(v) for v in f(x, rng.uniform(-1, 1, 4), R,
                                            ism.gains.to_vector(),
                                            model.params.to_vector(), omega))
        assert bound <= 0
        assert dV == pytest.approx(bound, rel=1e-10, abs=1e-10)


def test_integral_smc_has_no_altitude_offset_where_sliding_mode_has_one():
    """A 0.55 kg plant, both laws believing 0.65 kg, the same surface slope
    (c = 2 lambda), reaching gains and boundary layer.  The plain law settles
    where its reaching law balances the mass error, s = c e with
    k1 sat(s/phi) + k2 s = g (m/m0 - 1) (closed form); the integral law ends
    at z_d."""
    model = thesis_model()
    m, m0, g = 0.55, 0.65, model.params.g
    sc = Scenario.tilt(15, t_final=20.0, params=model.params.replace(mass=m))
    ism = IntegralSlidingMode(switching="saturation", boundary_layer=0.05)
    lam, k1, k2 = (getattr(ism.gains, f"altitude_{n}") for n in ("lambda", "k1", "k2"))
    smc = qc.SlidingMode(switching="saturation", boundary_layer=0.05,
                         gains=qc.SMCGains().replace(altitude_c=2 * lam, altitude_k1=k1,
                                                     altitude_k2=k2))
    r_i, r_s = qc.simulate(model, ism, sc), qc.simulate(model, smc, sc)
    v = g * (m / m0 - 1)             # the acceleration the law must ask for at rest
    phi = 0.05
    s = v / (k1 / phi + k2) if abs(v / (k1 / phi + k2)) <= phi else (v - np.sign(v) * k1) / k2
    offset = s / (2 * lam)           # e = z_d - z
    assert r_s["z"][-1] == pytest.approx(4.0 - offset, abs=1e-6)
    assert abs(offset) > 0.05
    assert abs(r_i["z"][-1] - 4.0) < 1e-6
    # the integral holds what the boundary layer would leave: s = e' + 2 lam e + lam^2 zeta
    s_i = -r_i["dz"] + 2 * lam * (4.0 - r_i["z"]) + lam**2 * r_i["int_e_z"]
    assert s_i[-1] == pytest.approx(s, rel=1e-4)


# ---------------------------------------------------------------------------
# the toolbox around them
# ---------------------------------------------------------------------------
def test_batch_tune_codegen_and_position_loop(tmp_path):
    model = thesis_model()
    short = Scenario.tilt(15, t_final=2.0)
    for law in (AdaptiveBackstepping(), IntegralSlidingMode()):
        one = qc.simulate(model, law, short)
        batch = qc.simulate_batch(model, law, short,
                                  params=[model.params, model.params.replace(mass=0.6)])
        np.testing.assert_allclose(batch[0].x, one.x, rtol=0, atol=1e-12)
        assert batch[1].xc.shape == (one.xc.shape[0], law.n_states)
        code = qc.codegen(law, tmp_path / type(law).__name__, model=model)
        assert code.nxc == law.n_states and code.source.stat().st_size > 0
        Rm = np.zeros((6, 5))
        Rm[3, 0] = 3.0                                       # hover at 3 m
        R = Rm.reshape(code.function.size_in(2), order="F")
        u, xc_next = code.function(model.hover_state(3.0), law.initial_state(None, None), R)
        np.testing.assert_allclose(np.asarray(u).ravel()[0], model.params.mass * model.params.g,
                                   rtol=1e-9)
    # the integrator check linearizes at zero controller states: the law as designed
    for law, space in ((AdaptiveBackstepping(), {"gamma_mass": (1.0, 8.0), "a4_z": (0.5, 8.0)}),
                       (IntegralSlidingMode(), {"altitude_lambda": (0.5, 3.0)})):
        with warnings.catch_warnings():  # a 4 x 2 budget on 2 s: the optimum may sit on a bound
            warnings.simplefilter("ignore", RuntimeWarning)
            res = qc.tune(law, space, short, model=model, popsize=4, maxiter=2, rng=1, workers=1)
        assert np.isfinite(res.cost) and isinstance(res.gains, law.gains_type)
        for name, (lo, hi) in space.items():
            assert lo <= getattr(res.gains, name) <= hi
    pos = qc.PositionController(AdaptiveBackstepping())
    assert pos.state_names[3:] == AdaptiveBackstepping.state_names
    sc = Scenario(x0={"z": 1.0}, references={"x": 0.5, "z": 1.0}, t_final=6.0)
    r = qc.simulate(qc.QuadrotorModel(), pos, sc)
    assert abs(r["x"][-1] - 0.5) < 0.02 and abs(r["z"][-1] - 1.0) < 1e-3


def test_validation_names_the_field():
    with pytest.raises(ValueError, match="mass_min"):
        AdaptiveBacksteppingGains(mass_min=1.2)
    with pytest.raises(ValueError, match="mass_max"):
        AdaptiveBacksteppingGains(mass_max=0.9)
    with pytest.raises(ValueError, match="gamma_force"):
        AdaptiveBacksteppingGains(gamma_force=-1.0)
    with pytest.raises(ValueError, match="projection_layer"):
        AdaptiveBacksteppingGains(projection_layer=0.7)
    with pytest.raises(ValueError, match="torque_max"):
        AdaptiveBacksteppingGains(torque_max=0.0)
    with pytest.raises(ValueError, match="altitude_lambda"):
        IntegralSMCGains(altitude_lambda=0.0)
    with pytest.raises(ValueError, match="switching"):
        IntegralSlidingMode(switching="sine")
    with pytest.raises(ValueError, match="boundary_layer"):
        IntegralSlidingMode(boundary_layer=-1.0)
    with pytest.raises(ValueError, match="actuation"):
        AdaptiveBackstepping(qc.QuadrotorModel(actuation="voltage"))
    with pytest.raises(TypeError, match="lyapunov_function"):
        AdaptiveBackstepping().lyapunov(np.zeros(12))


def test_structure_and_expressions():
    ab, ism = AdaptiveBackstepping(), IntegralSlidingMode()
    assert ab.structure_key() == AdaptiveBackstepping().structure_key()
    assert ism.structure_key() != IntegralSlidingMode(switching="tanh").structure_key()
    assert "mass_error" in str(ab.expression("altitude"))
    assert "int_e_psi" in str(ism.expression("yaw"))
    f = ab.function()
    assert f.name_in() == ["x", "xc", "R", "k", "p", "Omega_r"]
    m = ab.design_model()
    R = np.zeros((6, 5))
    R[3, 0] = 3.0
    U, xcd = f(m.hover_state(3.0), ab.initial_state(None, None), R, ab.gains.to_vector(),
               m.params.to_vector(), 0.0)
    # hover at the believed mass: U1 = m0 g and the estimates rest
    assert float(U[0]) == pytest.approx(m.params.mass * m.params.g, rel=1e-12)
    assert np.abs(np.asarray(xcd)).max() == 0.0
