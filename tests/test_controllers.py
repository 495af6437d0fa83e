"""Contract tests shared by every controller of the package.

Each law, whatever it is, must: build a CasADi law of the documented shape,
accept gains as a Gains instance or a dict, keep its gains out of its
structure key, copy itself with other gains, and be a python-control system
(``Controller.as_iosystem``) whose output is the law evaluated directly.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl.channels import CHANNELS, channel
from quadctl.controllers import REF_CHANNELS, DerivedLaw, RefView
from quadctl.controllers.base import reference_input_names

CASES = {
    "pid": (lambda: qc.PID(), qc.QuadrotorModel),
    "pid_filtered": (lambda: qc.PID(derivative_filter=100.0), qc.QuadrotorModel),
    "smc": (lambda: qc.SlidingMode(), qc.QuadrotorModel),
    "backstepping_wrench": (lambda: qc.Backstepping(level="wrench"), qc.QuadrotorModel),
    "backstepping_voltage": (lambda: qc.Backstepping(),
                             lambda: qc.QuadrotorModel(actuation="voltage")),
    "adaptive_backstepping": (lambda: qc.AdaptiveBackstepping(), qc.QuadrotorModel),
    "integral_smc": (lambda: qc.IntegralSlidingMode(), qc.QuadrotorModel),
}


@pytest.fixture(params=list(CASES))
def case(request):
    make, model = CASES[request.param]
    return make(), model()


def test_reference_rows_come_from_the_channel_table():
    assert REF_CHANNELS == tuple(c.state for c in CHANNELS)
    names = reference_input_names()
    assert len(names) == len(REF_CHANNELS) * RefView.ORDERS
    assert names[:len(REF_CHANNELS)] == [f"ref_{c}" for c in REF_CHANNELS]


def test_law_function_shapes(case):
    ctrl, m = case
    f = ctrl.law_function(m)
    assert f.size_in(0) == (m.nx, 1) and f.size_in(1) == (ctrl.n_states, 1)
    assert f.size_out(0) == (4, 1) and f.size_out(1)[0] == ctrl.n_states
    u, xcd = f(m.hover_state(3.0), np.zeros(ctrl.n_states),
               np.c_[[0, 0, 0, 3.0, 0, 0], np.zeros((6, RefView.ORDERS - 1))], ctrl.gains.to_vector(),
               m.params.to_vector())
    assert np.all(np.isfinite(np.asarray(u))) and np.all(np.isfinite(np.asarray(xcd)))


def test_gains_as_dict_and_structure_key(case):
    ctrl, _ = case
    name = ctrl.gains_type.names()[0]
    other = ctrl.with_gains(**{name: getattr(ctrl.gains, name) * 2})
    assert other.structure_key() == ctrl.structure_key()
    assert getattr(other.gains, name) == 2 * getattr(ctrl.gains, name)
    again = type(ctrl)(gains=ctrl.gains.to_dict()) if not isinstance(ctrl, DerivedLaw) \
        else type(ctrl)(None, ctrl.gains.to_dict(), **_options(ctrl))
    assert again.gains == ctrl.gains
    hash(ctrl.structure_key())


def _options(ctrl):
    return {"level": ctrl.level} if isinstance(ctrl, qc.Backstepping) else {}


def test_as_iosystem_is_the_law(case):
    """The python-control system outputs the law (adapted to the model) and
    integrates its controller states with the law's xc_dot."""
    pytest.importorskip("control")
    ctrl, m = case
    sys = ctrl.as_iosystem(m)
    assert sys.input_labels == list(m.state_names) + reference_input_names()
    assert sys.output_labels == list(m.input_names)
    assert sys.nstates == ctrl.n_states
    assert sys.params == ctrl.gains.to_dict()
    f = ctrl.law_function(m)
    rng = np.random.default_rng(3)
    x = m.hover_state(3.0)
    x[:12] += rng.uniform(-0.2, 0.2, 12)
    R = np.c_[rng.uniform(-0.2, 0.2, 6), np.zeros((6, RefView.ORDERS - 1))]
    R[3, 0] += 3.0
    xc = rng.uniform(-0.1, 0.1, ctrl.n_states)
    u, xcd = (np.asarray(v).ravel() for v in f(x, xc, R, ctrl.gains.to_vector(),
                                                 m.params.to_vector()))
    inp = np.r_[x, R.T.ravel()]           # vec(R): column-major, orders after channels
    np.testing.assert_allclose(sys.dynamics(0.0, xc, inp), xcd, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sys.output(0.0, xc, inp), u, rtol=1e-12, atol=1e-12)
    # gains are python-control params
    name = ctrl.gains_type.names()[0]
    sys2 = ctrl.with_gains(**{name: 2 * getattr(ctrl.gains, name)}).as_iosystem(m)
    np.testing.assert_allclose(
        sys.output(0.0, xc, inp, params={name: 2 * getattr(ctrl.gains, name)}),
        sys2.output(0.0, xc, inp), rtol=1e-12)


def test_wrench_law_drives_a_rotor_speed_model_through_adapt_command():
    pytest.importorskip("control")
    m = qc.QuadrotorModel(actuation="rotor_speed")
    sys = qc.PID().as_iosystem(m)
    assert sys.output_labels == ["Omega1", "Omega2", "Omega3", "Omega4"]
    x = m.hover_state(3.0)
    R = np.zeros((6, RefView.ORDERS))
    R[3, 0] = 3.0
    out = sys.output(0.0, np.zeros(4), np.r_[x, R.T.ravel()])
    np.testing.assert_allclose(out, m.params.hover_speed, rtol=1e-12)


def test_as_iosystem_rejects_bad_arguments():
    with pytest.raises(TypeError, match="model"):
        qc.PID().as_iosystem("quad")
    with pytest.raises(TypeError, match="params"):
        qc.PID().as_iosystem(qc.QuadrotorModel(), params={"mass": 1.0})


# -- the default structure key: constructor arguments are part of it --------------------
class _MatrixAltitude(qc.Controller):
    """U1 = m g + K [z_ref - z, -dz]: the matrix K is a constructor argument, not a gain,
    and the class does not write a structure_key of its own."""

    gains_type = qc.controllers.NoGains

    def __init__(self, K):
        super().__init__()
        self.K = np.asarray(K, dtype=float)

    def law(self, model, x, xc, ref, k, pc):
        P = model.param_dict(pc)
        z, dz = channel("altitude").index, channel("altitude").rate_index
        e = ca.vertcat(ref("altitude") - x[z], -x[dz])
        U1 = P["mass"] * P["g"] + ca.mtimes(ca.DM(self.K), e)
        return qc.ControlLaw(ca.vertcat(U1, 0, 0, 0), ca.SX(0, 1))


def test_custom_laws_with_different_arguments_give_different_results():
    """Two instances of a law whose matrices differ fly differently in one process;
    equal matrices share one compiled loop.  Checked against the analytic
    closed loop z'' = (kp e - kd dz) / m, whose step has a known overshoot."""
    m = qc.QuadrotorModel()
    sc = qc.Scenario(x0={"z": 3.0}, references={"z": 4.0}, t_final=6.0)
    mass = m.params.mass
    soft, stiff = [[1.0, 1.0]], [[8.0, 1.0]]
    runs = {}
    for name, K in (("soft", soft), ("stiff", stiff)):
        runs[name] = qc.simulate(m, _MatrixAltitude(K), sc)
        kp, kd = K[0]
        wn, zeta = np.sqrt(kp / mass), kd / (2 * np.sqrt(kp * mass))
        overshoot = 100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta ** 2)) if zeta < 1 else 0.0
        peak = (runs[name]["z"].max() - 4.0) * 100.0
        assert abs(peak - overshoot) < 0.5, (name, peak, overshoot, wn)
    assert not np.allclose(runs["soft"]["z"], runs["stiff"]["z"])
    a = qc.closed_loop(m, _MatrixAltitude(soft), sc)
    assert a.step is qc.closed_loop(m, _MatrixAltitude(np.array(soft)), sc).step
    assert a.step is not qc.closed_loop(m, _MatrixAltitude(stiff), sc).step


def test_default_structure_key_is_by_value():
    K = np.eye(2)
    assert _MatrixAltitude(K).structure_key() == _MatrixAltitude(K.copy()).structure_key()
    assert _MatrixAltitude(K).structure_key() != _MatrixAltitude(K[:1]).structure_key()
    hash(_MatrixAltitude(K).structure_key())
    for ctrl in (qc.PID(), qc.SlidingMode(), qc.Backstepping()):     # options by value too
        assert ctrl.structure_key() == type(ctrl)().structure_key()


def test_memo_caches_are_not_part_of_the_key():
    smc = qc.SlidingMode()
    key = smc.structure_key()
    smc.describe()                                   # fills a symbol cache on the instance
    assert "_sym_cache" in vars(smc) and smc.structure_key() == key


class _Callback(_MatrixAltitude):
    def __init__(self, K, shaping):
        super().__init__(K)
        self.shaping = shaping


def test_attributes_without_a_value_key_fall_back_to_identity_and_warn():
    f = lambda e: e  # noqa: E731 - a function cannot be compared by value
    with pytest.warns(UserWarning, match="override structure_key"):
        a = _Callback([[1.0, 1.0]], f).structure_key()
    assert a == _Callback([[1.0, 1.0]], f).structure_key()         # the same function
    assert a != _Callback([[1.0, 1.0]], lambda e: e).structure_key()
