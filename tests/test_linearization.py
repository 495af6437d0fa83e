"""Tests for quadctl.linearization (linearize, channel_tf, as_iosystem).

Oracles from outside the code under test:

* the hover Jacobians derived by hand from eqs 3.32 and 4.11 (written out
  below, entry by entry), and the textbook channel transfer functions
  ``(l/Ixx)/s^2``, ``(l/Iyy)/s^2``, ``(1/Izz)/s^2``, ``(1/m)/s^2``,
  ``g (l/Iyy)/s^4`` and ``-g (l/Ixx)/s^4``;
* python-control's own finite-difference ``control.linearize`` of the
  model's ``NonlinearIOSystem``;
* central finite differences of the numeric right-hand side ``model.rhs``
  at random tilted, spinning, moving states;
* the frequency response of the full (non-minimal) state-space model,
  against which the minimal transfer functions are checked.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadctl as qc
from quadctl.linearization import as_iosystem, channel_tf, linearize
from quadctl.params import PARAM_NAMES

P = qc.QuadrotorParams()
S = {n: i for i, n in enumerate(qc.STATE_NAMES)}


@pytest.fixture(scope="module")
def model():
    return qc.QuadrotorModel()


@pytest.fixture(scope="module")
def ideal():
    return qc.QuadrotorModel(ideal_actuators=True)


def hand_hover_matrices(p: qc.QuadrotorParams):
    """A, B of the hover linearization, derived by hand.

    Rotations (eq 3.32 with the drag of eq 3.6): at hover all rates and the
    relative rotor speed vanish, so ``phi'' = (l U2 - kr_x phi') / Ixx`` etc.
    Translation (z up, eq 4.11 form): with ``U1 = m g`` and ``psi = 0``,
    ``x'' = g theta - kt_x x'/m``, ``y'' = -g phi - kt_y y'/m``,
    ``z'' = U1/m - g - kt_z z'/m``.
    """
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    for a, b in (("phi", "dphi"), ("theta", "dtheta"), ("psi", "dpsi"), ("z", "dz"), ("x", "dx"),
                 ("y", "dy")):
        A[S[a], S[b]] = 1.0
    A[S["dphi"], S["dphi"]] = -p.kr_x / p.Ixx
    A[S["dtheta"], S["dtheta"]] = -p.kr_y / p.Iyy
    A[S["dpsi"], S["dpsi"]] = -p.kr_z / p.Izz
    A[S["dz"], S["dz"]] = -p.kt_z / p.mass
    A[S["dx"], S["dx"]] = -p.kt_x / p.mass
    A[S["dy"], S["dy"]] = -p.kt_y / p.mass
    A[S["dx"], S["theta"]] = p.g
    A[S["dy"], S["phi"]] = -p.g
    B[S["dz"], 0] = 1.0 / p.mass
    B[S["dphi"], 1] = p.arm_length / p.Ixx
    B[S["dtheta"], 2] = p.arm_length / p.Iyy
    B[S["dpsi"], 3] = 1.0 / p.Izz
    return A, B


# ---------------------------------------------------------------------------
# hover linearization
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("ideal_actuators", [False, True])
@pytest.mark.parametrize("params", [
    P,
    P.replace(mass=0.55, Ixx=8e-3, arm_length=0.25),
    P.replace(kt_x=0.1, kt_y=0.2, kt_z=0.3, kr_x=1e-3, kr_y=2e-3, kr_z=3e-3),
], ids=["table31", "other_inertia", "with_drag"])
def test_hover_matches_hand_derivation(params, ideal_actuators):
    m = qc.QuadrotorModel(params, ideal_actuators=ideal_actuators)
    sys = linearize(m)
    A, B = hand_hover_matrices(params)
    np.testing.assert_allclose(sys.A, A, rtol=0, atol=1e-10)
    np.testing.assert_allclose(sys.B, B, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(sys.C, np.eye(12))
    np.testing.assert_array_equal(sys.D, np.zeros((12, 4)))


def test_hover_at_altitude_and_explicit_operating_point(model):
    # the hover Jacobian does not depend on z; explicit == default op point
    a = linearize(model)
    b = linearize(model, model.hover_state(z=4.0), model.hover_input())
    c = linearize(model, {"z": 4.0}, {"U1": P.mass * P.g})
    np.testing.assert_allclose(a.A, b.A, atol=1e-12)
    np.testing.assert_allclose(b.A, c.A, atol=0)
    np.testing.assert_allclose(b.B, c.B, atol=0)


def test_labels_are_kept(model):
    sys = linearize(model)
    assert sys.state_labels == list(qc.STATE_NAMES)
    assert sys.input_labels == ["U1", "U2", "U3", "U4"]
    assert sys.output_labels == list(qc.STATE_NAMES)
    sub = linearize(model, outputs=["phi", "z"])
    assert sub.output_labels == ["phi", "z"]
    np.testing.assert_array_equal(sub.C[0], np.eye(12)[S["phi"]])
    np.testing.assert_array_equal(sub.C[1], np.eye(12)[S["z"]])


def test_disturbance_inputs(model):
    sys = linearize(model, disturbances=True)
    assert sys.input_labels == ["U1", "U2", "U3", "U4", "fx", "fy", "fz", "tx", "ty", "tz",
                                "wx", "wy", "wz"]
    Bd = sys.B[:, 4:]
    expected = np.zeros((12, 9))     # the wind acts through the aerodynamic terms only
    expected[S["dx"], 0] = expected[S["dy"], 1] = expected[S["dz"], 2] = 1 / P.mass
    expected[S["dphi"], 3], expected[S["dtheta"], 4], expected[S["dpsi"], 5] = (
        1 / P.Ixx, 1 / P.Iyy, 1 / P.Izz)
    np.testing.assert_allclose(Bd, expected, atol=1e-10)


@pytest.mark.parametrize("fidelity", ["thesis", "exact"])
def test_hover_matches_python_control_finite_differences(fidelity):
    m = qc.QuadrotorModel(fidelity=fidelity)
    sys_fd = ct.linearize(m.as_iosystem(), m.hover_state(z=3.0), m.hover_input())
    sys = linearize(m, m.hover_state(z=3.0))
    np.testing.assert_allclose(sys.A, sys_fd.A, rtol=0, atol=1e-5)
    np.testing.assert_allclose(sys.B, sys_fd.B, rtol=0, atol=1e-5)


# ---------------------------------------------------------------------------
# off hover: tilted, spinning, moving
# ---------------------------------------------------------------------------
def central_differences(m, x, u, p, h=1e-5):
    f = lambda xx, uu: m.rhs(xx, uu, p)  # noqa: E731
    A = np.empty((m.nx, m.nx))
    B = np.empty((m.nx, m.nu))
    for i in range(m.nx):
        e = np.zeros(m.nx)
        e[i] = h * max(1.0, abs(x[i]))
        A[:, i] = (f(x + e, u) - f(x - e, u)) / (2 * e[i])
    for j in range(m.nu):
        e = np.zeros(m.nu)
        e[j] = h * max(1.0, abs(u[j]))
        B[:, j] = (f(x, u + e) - f(x, u - e)) / (2 * e[j])
    return A, B


_MODELS = {}


def _model(fidelity, ideal_act):
    key = (fidelity, ideal_act)
    if key not in _MODELS:
        _MODELS[key] = qc.QuadrotorModel(fidelity=fidelity, ideal_actuators=ideal_act)
    return _MODELS[key]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), fidelity=st.sampled_from(["thesis", "exact"]),
       ideal_act=st.booleans())
def test_off_hover_matches_central_differences(seed, fidelity, ideal_act):
    rng = np.random.default_rng(seed)
    m = _model(fidelity, ideal_act)
    x = np.zeros(12)
    x[[0, 2]] = rng.uniform(-1.0, 1.0, 2)         # roll, pitch up to 57 deg
    x[4] = rng.uniform(-math.pi, math.pi)          # any heading
    x[[1, 3, 5]] = rng.uniform(-5.0, 5.0, 3)       # spinning [rad/s]
    x[[6, 8, 10]] = rng.uniform(-10.0, 10.0, 3)
    x[[7, 9, 11]] = rng.uniform(-3.0, 3.0, 3)
    # inputs well inside the feasible rotor set (the clipping is not differentiable at its edge)
    hover = m.hover_input()
    u = hover * rng.uniform(0.6, 1.6) + np.array([0.0, *rng.uniform(-0.4, 0.4, 2),
                                                  rng.uniform(-0.01, 0.01)])
    p = P.replace(kt_x=0.05, kr_y=1e-3)
    w2 = m.mixer_inverse(u, p.to_vector())
    assert np.all(np.asarray(w2) > 0)
    sys = linearize(m, x, u, p)
    A_fd, B_fd = central_differences(m, x, u, p)
    for M, M_fd in ((sys.A, A_fd), (sys.B, B_fd)):
        scale = np.abs(M_fd).max()
        np.testing.assert_allclose(M, M_fd, rtol=1e-6, atol=1e-6 * scale)


def test_off_hover_differs_from_hover(model):
    # sanity: at a tilted spinning state the coupling terms appear
    x = model.hover_state()
    x[[0, 1, 2, 3, 5]] = [0.5, 1.0, -0.3, 2.0, -1.5]
    A = linearize(model, x).A
    assert abs(A[S["dphi"], S["dtheta"]]) > 1e-3     # (Iyy - Izz) psi' / Ixx
    assert abs(A[S["dz"], S["phi"]]) > 1.0           # -g tan(phi)-like tilt loss


# ---------------------------------------------------------------------------
# channel transfer functions
# ---------------------------------------------------------------------------
def analytic_channels(p):
    s = ct.tf("s")
    return {
        "roll": (p.arm_length / p.Ixx) / s**2,
        "pitch": (p.arm_length / p.Iyy) / s**2,
        "yaw": (1.0 / p.Izz) / s**2,
        "altitude": (1.0 / p.mass) / s**2,
        "x": (p.g * p.arm_length / p.Iyy) / s**4,
        "y": (-p.g * p.arm_length / p.Ixx) / s**4,
    }


@pytest.mark.parametrize("params", [P, P.replace(mass=0.55, Iyy=9e-3, Izz=1.5e-2)])
@pytest.mark.parametrize("channel", ["roll", "pitch", "yaw", "altitude", "x", "y"])
def test_channel_tf_is_the_analytic_one(channel, params):
    m = qc.QuadrotorModel(params)
    G = channel_tf(m, channel)
    ref = analytic_channels(params)[channel]
    num, den = G.num[0][0], G.den[0][0]
    rnum, rden = ref.num[0][0], ref.den[0][0]
    k = rden[0]
    np.testing.assert_allclose(den / den[0], rden / k, atol=1e-12)
    np.testing.assert_allclose(num / den[0], rnum / k, rtol=1e-10)
    assert G.name == f"G_{channel}"


@pytest.mark.parametrize("alias,channel,io", [
    ("phi", "roll", ("U2", "phi")), ("theta", "pitch", ("U3", "theta")),
    ("psi", "yaw", ("U4", "psi")), ("z", "altitude", ("U1", "z")),
    ("x", "x", ("U3", "x")), ("y", "y", ("U2", "y"))])
def test_channel_aliases_and_labels(model, alias, channel, io):
    G = channel_tf(model, alias)
    assert (G.input_labels, G.output_labels) == ([io[0]], [io[1]])
    H = channel_tf(model, channel)
    np.testing.assert_array_equal(G.num[0][0], H.num[0][0])


def test_channel_tf_off_hover_equals_full_frequency_response(model):
    x = model.hover_state(z=2.0)
    x[[0, 1, 2, 3, 4, 5]] = [0.3, 0.8, -0.2, -1.1, 0.7, 2.0]
    u = model.hover_input() * 1.1
    sys = linearize(model, x, u)
    w = np.array([0.3, 1.7, 9.0, 55.0])
    for ch, (out, inp) in {"roll": ("phi", "U2"), "x": ("x", "U3"), "altitude": ("z", "U1")}.items():
        G = channel_tf(model, ch, x, u)
        i, j = model.state_names.index(out), model.input_names.index(inp)
        full = np.array([(sys.C[[i]] @ np.linalg.solve(1j * wk * np.eye(12) - sys.A,
                                                        sys.B[:, [j]])).item() for wk in w])
        np.testing.assert_allclose(np.asarray(G(1j * w)).ravel(), full, rtol=1e-7)
        # and it is minimal: no more states than the full model, no cancelling pairs
        assert G.den[0][0].size - 1 <= 12


def test_channel_tf_minimal_order_at_hover(model):
    orders = {ch: channel_tf(model, ch).den[0][0].size - 1
              for ch in ("roll", "pitch", "yaw", "altitude", "x", "y")}
    assert orders == {"roll": 2, "pitch": 2, "yaw": 2, "altitude": 2, "x": 4, "y": 4}


# ---------------------------------------------------------------------------
# as_iosystem: python-control works on it
# ---------------------------------------------------------------------------
def test_as_iosystem_labels_and_params(model):
    sys = as_iosystem(model)
    assert isinstance(sys, ct.NonlinearIOSystem)
    assert sys.state_labels == list(qc.STATE_NAMES)
    assert sys.input_labels == ["U1", "U2", "U3", "U4"]
    assert sys.output_labels == list(qc.STATE_NAMES)
    assert list(sys.params) == list(PARAM_NAMES)
    assert sys.params["mass"] == P.mass
    # the model's method delegates here
    assert model.as_iosystem().state_labels == sys.state_labels


def test_as_iosystem_input_output_response_with_params(model):
    sys = model.as_iosystem()
    T = np.linspace(0.0, 1.0, 101)
    U = np.tile(model.hover_input()[:, None], (1, T.size))   # thrust m0 g with m0 = 0.65
    x0 = model.hover_state(z=3.0)
    r = ct.input_output_response(sys, T, U, x0, params={"mass": 0.55},
                                 solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    a = P.mass * P.g / 0.55 - P.g                           # the lighter vehicle climbs
    np.testing.assert_allclose(r.outputs[S["z"]], 3.0 + 0.5 * a * T**2, rtol=1e-8)
    np.testing.assert_allclose(r.outputs[S["phi"]], 0.0, atol=1e-12)


def test_as_iosystem_interconnect_and_linearize(model):
    plant = model.as_iosystem(outputs=["z", "dz"], name="plant")
    kp, kd, z_ref = 2.0, 3.0, 1.0
    mg = P.mass * P.g

    def ctrl_out(t, x, u, params):
        r, z, dz = u
        return np.array([mg + P.mass * (kp * (r - z) - kd * dz), 0.0, 0.0, 0.0])

    ctrl = ct.nlsys(None, ctrl_out, inputs=["z_ref", "z", "dz"],
                    outputs=["U1", "U2", "U3", "U4"], name="ctrl")
    cl = ct.interconnect([plant, ctrl], inputs=["z_ref"], outputs=["z"])
    T = np.linspace(0.0, 8.0, 81)
    r = ct.input_output_response(cl, T, z_ref, model.hover_state(),
                                 solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11})
    # z'' = kp (z_ref - z) - kd z': poles of s^2 + 3 s + 2 are -1 and -2
    assert abs(np.ravel(r.outputs)[-1] - z_ref) < 1e-2
    lin = ct.linearize(cl, model.hover_state(z=z_ref), [z_ref])
    eig = np.sort(np.linalg.eigvals(lin.A).real)
    np.testing.assert_allclose(eig[:2], [-2.0, -1.0], atol=1e-5)
    assert np.all(eig <= 1e-9)


def test_as_iosystem_disturbances(model):
    sys = model.as_iosystem(disturbances=True)
    assert sys.input_labels[4:] == ["fx", "fy", "fz", "tx", "ty", "tz", "wx", "wy", "wz"]
    x = model.hover_state()
    u = np.r_[model.hover_input(), 0.0, 0.0, 1.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(sys._rhs(0.0, x, u)[S["dz"]], 1.3 / P.mass, rtol=1e-12)


# ---------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------
def test_bad_channel(model):
    with pytest.raises(ValueError, match="channel"):
        channel_tf(model, "bogus")
    with pytest.raises(ValueError, match="channel"):
        channel_tf(model, 3)


@pytest.mark.parametrize("kw,name", [
    ({"x_op": np.zeros(11)}, "x_op"),
    ({"x_op": np.zeros((3, 5))}, "x_op"),
    ({"x_op": np.r_[np.nan, np.zeros(11)]}, "x_op"),
    ({"x_op": {"phi": math.inf}}, "x_op"),
    ({"x_op": {"bogus": 1.0}}, "x_op"),
    ({"u_op": [1.0, 2.0]}, "u_op"),
    ({"u_op": [np.nan, 0, 0, 0]}, "u_op"),
    ({"d_op": np.full(6, np.nan)}, "d_op"),
    ({"params": np.full(len(PARAM_NAMES), np.nan)}, "params"),
    ({"params": np.ones(3)}, "params"),
])
def test_bad_operating_point(model, kw, name):
    with pytest.raises(ValueError, match=name):
        linearize(model, **kw)
    if "d_op" not in kw:
        with pytest.raises(ValueError, match=name):
            channel_tf(model, "roll", **kw)


def test_bad_outputs_and_models(model):
    with pytest.raises(ValueError, match="outputs"):
        linearize(model, outputs=["phi", "nope"])
    with pytest.raises(ValueError, match="outputs"):
        as_iosystem(model, outputs=["nope"])
    with pytest.raises(TypeError, match="model"):
        linearize("not a model")
    with pytest.raises(ValueError, match="actuation"):
        channel_tf(qc.QuadrotorModel(actuation="rotor_speed"), "roll")
    with pytest.raises(ValueError, match="tol"):
        channel_tf(model, "roll", tol=2.0)


def test_voltage_model_linearizes():
    m = qc.QuadrotorModel(actuation="voltage")
    sys = linearize(m)
    assert sys.nstates == 16 and sys.input_labels == ["v1", "v2", "v3", "v4"]
    # hover is an equilibrium of the voltage-level model too
    np.testing.assert_allclose(m.rhs(m.hover_state(), m.hover_input()), 0.0, atol=1e-9)
    # motor poles: -(r1 + 2 r2 Omega_h) = -1 / motor time constant
    motor = np.diag(sys.A)[12:]
    np.testing.assert_allclose(motor, -1.0 / P.motor_time_constant, rtol=1e-10)


# ---------------------------------------------------------------------------
# every model option: finite Jacobians that are the derivatives
# ---------------------------------------------------------------------------
MODEL_OPTIONS = [
    dict(actuation="wrench"),
    dict(actuation="wrench", ideal_actuators=True),
    dict(actuation="wrench", allocation="priority"),
    dict(actuation="rotor_speed"),
    dict(actuation="voltage"),
]


def _central_differences_d(m, x, u, p, h=1e-5):
    f = lambda dd: m.rhs(x, u, p, dd)  # noqa: E731
    Bd = np.empty((m.nx, m.nd))
    for j in range(m.nd):
        e = np.zeros(m.nd)
        e[j] = h
        Bd[:, j] = (f(e) - f(-e)) / (2 * h)
    return Bd


@pytest.mark.parametrize("fidelity", ["thesis", "exact"])
@pytest.mark.parametrize("options", MODEL_OPTIONS, ids=lambda o: "-".join(map(str, o.values())))
def test_every_model_option_linearizes_finite_at_hover(options, fidelity):
    """A, B and Bd at hover are finite and equal central differences of model.rhs.

    (The priority allocation once gave NaN in B: the derivative of a safe
    division through the branch not taken.)"""
    m = qc.QuadrotorModel(fidelity=fidelity, **options)
    x, u = m.hover_state(z=2.0), m.hover_input()
    sys = linearize(m, x, u, disturbances=True)
    A, B, Bd = sys.A, sys.B[:, :m.nu], sys.B[:, m.nu:]
    for M in (A, B, Bd):
        assert np.isfinite(M).all()
    A_fd, B_fd = central_differences(m, x, u, P)
    for M, M_fd in ((A, A_fd), (B, B_fd), (Bd, _central_differences_d(m, x, u, P))):
        scale = np.abs(M_fd).max()
        np.testing.assert_allclose(M, M_fd, rtol=1e-6, atol=1e-6 * scale)


def test_priority_allocation_has_the_channel_transfer_functions():
    """At hover no rotor saturates, so the priority allocation is the clip
    one: the same double integrators (channel_tf failed on NaN before)."""
    mp = qc.QuadrotorModel(allocation="priority")
    for ch in ("roll", "pitch", "yaw", "altitude"):
        G, G0 = channel_tf(mp, ch), channel_tf(qc.QuadrotorModel(), ch)
        np.testing.assert_allclose(G.num[0][0], G0.num[0][0], rtol=1e-9)
        np.testing.assert_allclose(G.den[0][0], G0.den[0][0], rtol=1e-9)


@pytest.mark.parametrize("options", MODEL_OPTIONS, ids=lambda o: "-".join(map(str, o.values())))
def test_every_closed_loop_linearizes_finite(options):
    """The closed loop of every model option with the PID: finite A and B."""
    cl = qc.closed_loop(qc.QuadrotorModel(**options), qc.PID())
    sys = cl.linearize({"altitude": 2.0}, disturbances=True)
    assert np.isfinite(sys.A).all() and np.isfinite(sys.B).all()


def test_saturated_rotors_linearize_finite():
    """A rotor clipped to omega_min = 0: its speed's derivative is 0, not
    inf * 0 = NaN, and the Jacobians equal central differences (the point
    is away from the clip's kinks)."""
    m = qc.QuadrotorModel()
    x = m.hover_state()
    x[[1, 3, 5]] = [0.5, -0.3, 0.8]                # spinning: the gyroscopic term matters
    u = np.array([1.0, 1.0, 0.0, 0.0])               # rotor 2 or 4 needs Omega^2 < 0
    w2 = np.asarray(m.mixer_inverse(u, P.to_vector())).ravel()
    assert (w2 < 0).any() and (w2 > 0).any()
    sys = linearize(m, x, u)
    assert np.isfinite(sys.A).all() and np.isfinite(sys.B).all()
    A_fd, B_fd = central_differences(m, x, u, P, h=1e-7)
    for M, M_fd in ((sys.A, A_fd), (sys.B, B_fd)):
        np.testing.assert_allclose(M, M_fd, rtol=1e-5, atol=1e-6 * np.abs(M_fd).max())


def test_priority_allocation_scaling_torques_linearizes_finite():
    """Torques whose spread exceeds the rotors' range (omega_max = 200 rad/s):
    the scaled branch, finite and equal to central differences."""
    p = P.replace(omega_max=200.0)
    m = qc.QuadrotorModel(p, allocation="priority")
    u = np.array([6.0, 1.5, -1.0, 0.02])
    x = m.hover_state()
    sys = linearize(m, x, u, p)
    assert np.isfinite(sys.A).all() and np.isfinite(sys.B).all()
    A_fd, B_fd = central_differences(m, x, u, p, h=1e-7)
    for M, M_fd in ((sys.A, A_fd), (sys.B, B_fd)):
        np.testing.assert_allclose(M, M_fd, rtol=1e-5, atol=1e-6 * np.abs(M_fd).max())
    # the torques are really scaled, all by one factor (their ratios are kept)
    U = np.asarray(m.actuator(x, u, p.to_vector())[0]).ravel()
    assert 0 < U[1] < u[1]
    np.testing.assert_allclose(U[1:] / u[1:], U[1] / u[1], rtol=1e-9)
