"""Linear laws in the nonlinear loop: StateFeedback and LinearController.

Checked against things outside the adapter: python-control's LQR and its
linearization (the closed loop's poles are eig(A - B K), and those of the
textbook interconnection of plant and compensator), and the nonlinear
recovery from the thesis's 15 degree tilt.
"""

from __future__ import annotations

import numpy as np
import pytest

import quadctl as qc
from quadctl.controllers.base import reference_input_names
from quadctl.channels import ANGLE_CHANNELS, channel
from quadctl.controllers import LinearController, StateFeedback

ct = pytest.importorskip("control")

Z_OP = 4.0


@pytest.fixture(scope="module")
def model():
    return qc.QuadrotorModel()


@pytest.fixture(scope="module")
def lin(model):
    return qc.linearize(model, {"z": Z_OP})


@pytest.fixture(scope="module")
def lqr_gain(lin):
    Q = np.eye(12)
    for name in ANGLE_CHANNELS:                     # weight the angles 10x
        Q[channel(name).index, channel(name).index] = 10.0
    K, _, _ = ct.lqr(lin, Q, np.eye(4))
    return K


def _sorted(p):
    p = np.asarray(p, dtype=complex)
    return p[np.lexsort((p.imag.round(6), p.real.round(6)))]


def test_closed_loop_poles_are_eig_a_minus_bk(model, lin, lqr_gain):
    cl = qc.closed_loop(model, StateFeedback(lqr_gain, {"z": Z_OP}))
    sys = cl.linearize({"altitude": Z_OP})
    expected = np.linalg.eigvals(lin.A - lin.B @ lqr_gain)
    assert sys.nstates == 12
    np.testing.assert_allclose(_sorted(sys.poles()), _sorted(expected), rtol=1e-7, atol=1e-9)


def test_lqr_recovers_from_a_15_degree_tilt(model, lqr_gain):
    sc = qc.Scenario.tilt(15, z_ref=Z_OP, t_final=8.0)
    r = qc.simulate(model, StateFeedback(lqr_gain, {"z": Z_OP}), sc)
    assert not r.diverged
    tail = r.t > 6.0
    for name in ANGLE_CHANNELS:
        assert np.max(np.abs(np.degrees(r[channel(name).state][tail]))) < 0.05, name
    assert np.max(np.abs(r["z"][tail] - Z_OP)) < 5e-3
    # the initial angles are 15 degrees, and they never grow beyond it
    assert np.max(np.abs(np.degrees(r["phi"]))) <= 15.0 + 1e-9


def test_references_enter_the_target(model, lqr_gain):
    """The altitude reference, not x_op, sets where the LQR holds the quadrotor."""
    sc = qc.Scenario(x0={"z": 3.0}, references={"z": 5.0}, t_final=10.0)
    r = qc.simulate(model, StateFeedback(lqr_gain, {"z": Z_OP}), sc)
    assert abs(r["z"][-1] - 5.0) < 1e-2
    # track=(): regulate to x_op whatever the reference
    r0 = qc.simulate(model, StateFeedback(lqr_gain, {"z": Z_OP}, track=()), sc)
    assert abs(r0["z"][-1] - Z_OP) < 1e-2


def test_dynamic_controller_poles_match_the_interconnection(model, lin, lqr_gain):
    """An LQR plus an integrator on z: poles of the textbook interconnection."""
    states = list(model.state_names)
    iz = states.index("z")
    Ac, Bc = np.zeros((1, 1)), np.zeros((1, 12))
    Bc[0, iz] = 1.0                                  # xc' = e_z
    Cc = np.zeros((4, 1))
    Cc[0, 0] = 2.0                                   # U1 += 2 * int e_z
    ctrl = LinearController(ct.ss(Ac, Bc, Cc, lqr_gain), {"z": Z_OP})
    assert ctrl.n_states == 1
    # e = -dx about the operating point: [dx; xc]' = [[A - B D, B C], [-Bc, Ac]] [dx; xc]
    A, B = lin.A, lin.B
    Acl = np.block([[A - B @ lqr_gain, B @ Cc], [-Bc, Ac]])
    sys = qc.closed_loop(model, ctrl).linearize({"altitude": Z_OP})
    np.testing.assert_allclose(_sorted(sys.poles()), _sorted(np.linalg.eigvals(Acl)),
                               rtol=1e-7, atol=1e-9)


def test_from_lti_static_and_dynamic(lqr_gain):
    static = StateFeedback.from_lti(ct.ss([], [], [], lqr_gain))
    assert isinstance(static, StateFeedback) and np.array_equal(static.K, lqr_gain)
    labelled = ct.ss([], [], [], lqr_gain[:, :2], inputs=["phi", "dphi"])
    assert StateFeedback.from_lti(labelled).states == ("phi", "dphi")
    pi = ct.ss(ct.tf([2.0, 1.0], [1.0, 0.0]))      # 2 + 1/s on the altitude error
    pad = np.zeros((3, 1))
    dyn = StateFeedback.from_lti(ct.ss(pi.A, pi.B, np.vstack([pi.C, pad]),
                                       np.vstack([pi.D, pad])), states=["altitude"])
    assert type(dyn) is LinearController and dyn.n_states == 1 and dyn.states == ("z",)
    with pytest.raises(ValueError, match="4 outputs"):   # a SISO transfer function: 1 output
        StateFeedback.from_lti(ct.tf([2.0, 1.0], [1.0, 0.0]), states=["z"])


def test_structure_key_by_matrix_value(model, lqr_gain):
    sc = qc.Scenario.tilt(15, z_ref=Z_OP, t_final=0.5)
    a = qc.closed_loop(model, StateFeedback(lqr_gain, {"z": Z_OP}), sc)
    b = qc.closed_loop(model, StateFeedback(lqr_gain.copy(), {"z": Z_OP}), sc)
    c = qc.closed_loop(model, StateFeedback(2 * lqr_gain, {"z": Z_OP}), sc)
    assert a.step is b.step and a.step is not c.step


def test_as_iosystem_outputs_the_law(model, lqr_gain):
    sf = StateFeedback(lqr_gain, {"z": Z_OP})
    sys = sf.as_iosystem(model)
    x = model.hover_state(Z_OP)
    x[0] = 0.1
    inp = np.concatenate([x, np.zeros(len(reference_input_names()))])
    inp[12 + 3] = Z_OP                               # ref_z
    u = sys.output(0.0, [], inp)
    p = model.params
    expected = np.array([p.mass * p.g, 0, 0, 0]) - lqr_gain @ (x - model.hover_state(Z_OP))
    np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("args, kwargs, exc, match", [
    (([[1.0, 2.0]],), {}, ValueError, "columns"),
    ((np.ones((3, 12)),), {}, ValueError, "4 outputs"),
    ((np.ones((4, 2)),), {"states": ["phi", "nope"]}, ValueError, "unknown state 'nope'"),
    ((np.ones((4, 2)),), {"states": ["phi", "roll"]}, ValueError, "twice"),
    ((np.full((4, 12), np.nan),), {}, ValueError, "finite"),
    ((np.ones((4, 12)),), {"output": "thrust"}, ValueError, "output"),
    ((np.ones((4, 12)),), {"output": "voltage"}, ValueError, "u_op is required"),
    ((np.ones((4, 12)), {"q": 1.0}), {}, ValueError, "x_op: unknown name 'q'"),
    ((np.ones((4, 2)),), {"states": ["phi", "dphi"], "track": ["z"]}, ValueError, "track"),
])
def test_bad_arguments(args, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        StateFeedback(*args, **kwargs)


def test_discrete_time_and_wrong_type_are_refused():
    with pytest.raises(ValueError, match="continuous-time"):
        LinearController(ct.ss([[0.5]], [[1.0]], np.ones((4, 1)), np.ones((4, 1)), dt=0.01),
                         states=["z"])
    with pytest.raises(TypeError, match="StateSpace"):
        LinearController("lqr")
