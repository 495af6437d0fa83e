"""Who flies the altitude in the position loop (``PositionController(altitude=...)``).

The default, ``altitude="outer"``, is the loop as it was: its ``U1`` flies z
for every inner law, so the three laws climb alike.  With ``"inner"`` each
law's own altitude channel flies z, and each climb is checked against the
law's own closed loop derived by hand from its equations (python-control
for the linear ones), not against numbers quadctl printed.

All climbs: hover at z = 1 m, a z reference of 1.2 m from t = 0 (x, y and yaw
held, so the attitude stays exactly level and the altitude dynamics are
``m z'' = U1 - m g - kt_z z'``), ideal actuators (the wrench applied is the
wrench commanded), the parameters the laws believe (Table 3.1).
"""

import math
import warnings

import casadi as ca
import control
import numpy as np
import pytest

import quadctl as qc
from quadctl.controllers.position import ALTITUDE_SOURCES, PositionController
from quadctl.tracking import tracking_metrics, tracking_table
from quadctl.trajectories import figure_eight

LAWS = {
    "PID": lambda: qc.PID(),
    "SMC": lambda: qc.SlidingMode(),
    "Backstepping": lambda: qc.Backstepping(level="wrench"),
}
MODEL = qc.QuadrotorModel(ideal_actuators=True)
P = MODEL.params
Z0, Z1, T_FINAL = 1.0, 1.2, 6.0
CLIMB = qc.Scenario(x0={"z": Z0}, references={"z": Z1}, t_final=T_FINAL, name="climb")


@pytest.fixture(scope="module")
def climbs():
    """(law, altitude) -> the 0.2 m climb."""
    return {(name, alt): qc.simulate(MODEL, PositionController(make(), altitude=alt), CLIMB,
                                     label=f"{name} {alt}")
            for name, make in LAWS.items() for alt in ALTITUDE_SOURCES}


# -- (a) the default is the loop as it was ----------------------------------------
def test_the_default_is_outer_and_gives_the_same_arrays():
    sc = figure_eight().scenario(t_final=3.0, params=P.replace(mass=0.55))
    for make in LAWS.values():
        plain, outer = PositionController(make()), PositionController(make(), altitude="outer")
        assert plain.altitude == "outer" and repr(plain) == repr(outer)
        assert plain.structure_key() == outer.structure_key()
        a, b = (qc.simulate(qc.QuadrotorModel(), c, sc) for c in (plain, outer))
        for field in ("x", "xc", "u", "wrench"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_outer_altitude_is_the_same_for_every_law(climbs):
    """The issue: with the outer loop's U1 the three laws climb identically; it is the
    loop's third-order error dynamics e''' + 6 e'' + 12 e' + 8 e = 0 (poles at -2)."""
    z = {name: climbs[name, "outer"]["z"] for name in LAWS}
    for name in LAWS:
        np.testing.assert_allclose(z[name], z["PID"], rtol=0, atol=1e-9)
    g = PositionController(qc.PID()).gains
    err = control.ss([[0, 1, 0], [0, 0, 1], [-g.z_ki, -g.z_kp, -g.z_kd]], [[0]] * 3,
                     [[0, 1, 0]], [[0]])             # state (xi, e, e'), e = z_r - z
    t = climbs["PID", "outer"].t
    e = control.initial_response(err, T=t, X0=[0.0, Z1 - Z0, 0.0]).outputs
    np.testing.assert_allclose(z["PID"], Z1 - e, rtol=0, atol=1e-8)


# -- (b) the inner law's own altitude channel -----------------------------------------
def test_inner_altitude_differs_between_the_laws(climbs):
    z = {name: climbs[name, "inner"]["z"] for name in LAWS}
    names = list(LAWS)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert np.abs(z[a] - z[b]).max() > 0.01, (a, b)
        assert np.abs(z[a] - climbs[a, "outer"]["z"]).max() > 0.02, a
    for r in climbs.values():                         # a pure climb: nothing tilts
        assert np.abs(r["phi"]).max() == 0.0 and np.abs(r["theta"]).max() == 0.0


def test_inner_pid_climbs_as_its_linear_altitude_loop(climbs):
    """PID altitude loop, acceleration output with tilt compensation (the defaults):
    U1 = m (kp e + ki int e + kd e' + g) at level attitude, so
    z'' = kp e + ki int e - kd z' - (kt_z / m) z' and, from hover at Z0 with the
    integrator at zero, z - Z0 is (Z1 - Z0) times the step response of
    (kp s + ki) / (s^3 + (kd + kt_z/m) s^2 + kp s + ki) (python-control)."""
    g = qc.PID().gains
    plant = control.tf([g.altitude_kp, g.altitude_ki],
                       [1.0, g.altitude_kd + P.kt_z / P.mass, g.altitude_kp, g.altitude_ki])
    r = climbs["PID", "inner"]
    want = Z0 + (Z1 - Z0) * control.step_response(plant, T=r.t).outputs
    np.testing.assert_allclose(r["z"], want, rtol=0, atol=1e-8)


def test_inner_sliding_mode_climbs_on_its_reaching_law(climbs):
    """Sliding mode (smc.py): e = z_r - z, s = c e + e', and the law makes
    s' = -k1 sign(s) - k2 s exactly.  From s0 = c e0 > 0:
    s(t) = (s0 + k1/k2) exp(-k2 t) - k1/k2 until it reaches s = 0 at
    t_r = ln(1 + k2 s0 / k1) / k2; meanwhile e' = s - c e gives
    e = e0 exp(-c t) + A (exp(-k2 t) - exp(-c t)) / (c - k2) - B (1 - exp(-c t)) / c
    (A = s0 + k1/k2, B = k1/k2); after t_r, on the surface, e decays like exp(-c t)."""
    g = qc.SlidingMode().gains
    c, k1, k2 = g.altitude_c, g.altitude_k1, g.altitude_k2
    e0 = Z1 - Z0
    s0 = c * e0
    A, B = s0 + k1 / k2, k1 / k2
    t_r = math.log(1.0 + k2 * s0 / k1) / k2
    assert 1.0 < t_r < T_FINAL - 1.0               # the climb shows both phases
    r = climbs["SMC", "inner"]
    t = r.t
    tt = np.minimum(t, t_r)
    e = (e0 * np.exp(-c * tt) + A * (np.exp(-k2 * tt) - np.exp(-c * tt)) / (c - k2)
         - B * (1.0 - np.exp(-c * tt)) / c)
    e = np.where(t <= t_r, e, e * np.exp(-c * np.clip(t - t_r, 0.0, 1.0)))
    # the reaching phase to RK4 accuracy; on the surface the sign switching of a
    # continuous law under fixed-step RK4 leaves |s| within k1 dt, so |e| within k1 dt / c
    before = t <= t_r
    np.testing.assert_allclose(r["z"][before], Z1 - e[before], rtol=0, atol=1e-6)
    assert np.abs(r["z"][~before] - (Z1 - e[~before])).max() < k1 * CLIMB.dt / c
    # the sliding variable itself, from the flown state (z_r' = 0): s = c (z_r - z) - z'
    s = c * (Z1 - r["z"]) - r["dz"]
    reaching = t < t_r - 0.1
    np.testing.assert_allclose(s[reaching], A * np.exp(-k2 * t[reaching]) - B, rtol=0,
                               atol=1e-4)


def test_inner_backstepping_climbs_with_its_error_dynamics(climbs):
    """Backstepping at the wrench level (backstepping.py): z1 = e, z2 = e' + a3 e and
    the law makes z2' = -z1 - a4 z2, so e'' + (a3 + a4) e' + (1 + a3 a4) e = 0
    (python-control's initial response of that second-order system)."""
    g = qc.Backstepping(level="wrench").gains
    a3, a4 = g.a3_z, g.a4_z
    err = control.ss([[0, 1], [-(1 + a3 * a4), -(a3 + a4)]], [[0], [0]], [[1, 0]], [[0]])
    r = climbs["Backstepping", "inner"]
    e = control.initial_response(err, T=r.t, X0=[Z1 - Z0, 0.0]).outputs
    np.testing.assert_allclose(r["z"], Z1 - e, rtol=0, atol=1e-8)


def test_int_z_keeps_its_name_and_records_the_z_error(climbs):
    r = climbs["PID", "inner"]
    assert r.controller_state_names[:3] == ("int_x", "int_y", "int_z")
    assert r.controller_state_names == climbs["PID", "outer"].controller_state_names
    # int_z = integral of z_r - z (trapezoidal sum of the flown error)
    e = Z1 - r["z"]
    want = np.concatenate([[0.0], np.cumsum(0.5 * (e[1:] + e[:-1]) * CLIMB.dt)])
    np.testing.assert_allclose(r["int_z"], want, rtol=0, atol=1e-6)


# -- the option itself --------------------------------------------------------------------
def test_structural_option_repr_and_validation():
    outer, inner = (PositionController(qc.PID(), altitude=a) for a in ALTITUDE_SOURCES)
    assert outer.structure_key() != inner.structure_key()
    assert "altitude=" not in repr(outer) and repr(inner).endswith(", altitude='inner')")
    assert outer.altitude_source == "outer loop"
    assert inner.altitude_source == "inner law (PID)"
    for bad in ("Inner", "z", None, 1):
        with pytest.raises(ValueError, match="altitude must be one of"):
            PositionController(qc.PID(), altitude=bad)


def test_the_idle_z_gains_are_warned_of():
    sc = qc.Scenario(x0={"z": 1.0}, references={"z": 1.0}, t_final=0.01)
    tuned = PositionController(qc.PID(), {"z_kp": 20.0, "z_kd": 9.0}, altitude="inner")
    with pytest.warns(RuntimeWarning, match=r"z_kp = 20, z_kd = 9 change nothing.*PID"):
        qc.simulate(MODEL, tuned, sc)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                # the defaults, or outer: no warning
        qc.simulate(MODEL, PositionController(qc.PID(), altitude="inner"), sc)
        qc.simulate(MODEL, PositionController(qc.PID(), {"z_kp": 20.0}), sc)


def test_the_z_gains_change_nothing_with_the_inner_altitude():
    sc = figure_eight().scenario(t_final=2.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)          # that they are idle
        runs = [qc.simulate(MODEL, PositionController(qc.PID(), g, altitude="inner"), sc)
                for g in ({}, {"z_kp": 30.0, "z_ki": 1.0, "z_kd": 2.0})]
    assert np.array_equal(runs[0].x, runs[1].x) and np.array_equal(runs[0].u, runs[1].u)


# -- (c) a law whose thrust reads the attitude it is given ----------------------------------
class _ThrustFromRoll(qc.Controller):
    """A wrench law whose U1 reads the roll reference (or the roll rate)."""

    def __init__(self, reads="reference"):
        super().__init__()
        self.reads = reads

    def law(self, model, x, xc, ref, k, pc):
        P_ = model.param_dict(pc)
        extra = ref("phi") if self.reads == "reference" else x[1]
        U1 = P_["mass"] * (P_["g"] + 2.0 * (ref("z") - x[6]) - 2.0 * x[7]) + 0.1 * extra
        return qc.ControlLaw(ca.vertcat(U1, 1.0 * (ref("phi") - x[0]), 0, 0), ca.SX(0, 1))


def test_a_thrust_that_reads_the_attitude_rows_is_refused():
    m = qc.QuadrotorModel()
    PositionController(_ThrustFromRoll(), altitude="outer").law_function(m)   # U1 unused: fine
    with pytest.raises(ValueError, match=r"_ThrustFromRoll's thrust U1 depends on the "
                                         r"roll/pitch reference rows \(phi order 0\)"):
        PositionController(_ThrustFromRoll(), altitude="inner").law_function(m)
    with pytest.raises(ValueError, match="SlidingMode's thrust U1 depends on the roll/pitch"):
        PositionController(qc.SlidingMode(saturation="priority"),
                           altitude="inner").law_function(m)


def test_a_thrust_that_reads_the_body_rates_is_refused():
    with pytest.raises(ValueError, match=r"angular acceleration.*_ThrustFromRoll"):
        PositionController(_ThrustFromRoll("rate"),
                           altitude="inner").law_function(qc.QuadrotorModel())


# -- (d) the tables say who flew z -----------------------------------------------------------
def test_the_tracking_table_states_the_altitude_source(climbs):
    runs = {"PID": climbs["PID", "outer"], "SMC": climbs["SMC", "inner"],
            "attitude only": qc.simulate(MODEL, qc.PID(), CLIMB)}
    tab = tracking_table(runs)
    assert "PID: altitude: outer loop sets U1" in tab.notes
    assert "SMC: altitude: inner law (SlidingMode) sets U1" in tab.notes
    assert not any(n.startswith("attitude only: altitude") for n in tab.notes)
    assert "altitude: inner law (SlidingMode)" in tab.to_markdown()
    assert tracking_metrics(runs["SMC"]).altitude_source == "inner law (SlidingMode)"
    assert tracking_metrics(runs["attitude only"]).altitude_source == ""
    assert runs["PID"].altitude_source == "outer loop"


# -- the emitted C code ------------------------------------------------------------------------
def test_codegen_of_the_inner_altitude_loop(tmp_path):
    from quadctl.ccode import codegen

    ctrl = PositionController(qc.SlidingMode(switching="tanh"), altitude="inner")
    m = qc.QuadrotorModel()
    code = codegen(ctrl, tmp_path, name="fly_inner")
    step = code.load()
    f = ctrl.law_function(m)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = m.hover_state(1.0) + rng.uniform(-0.1, 0.1, 12)
        R = np.zeros((6, 5))
        R[3, 0], R[4, 0], R[5, 0] = 1.2, 0.3, -0.2
        R[:, 1:] = rng.uniform(-0.2, 0.2, (6, 4))
        u, _ = step(x, np.zeros(3), R)
        want = np.array(f(x, np.zeros(3), R, ctrl.gains.to_vector(),
                          m.params.to_vector())[0]).ravel()
        np.testing.assert_allclose(np.asarray(u).ravel(), want, rtol=1e-12, atol=1e-12)


@pytest.mark.slow                       # two figure-eight flights and a twice-differentiated loop
@pytest.mark.parametrize("law", ["PID", "SMC"])
def test_inner_attitude_derivatives_are_the_time_derivatives_along_the_flight(law):
    """With the inner law's thrust, phi_d' and phi_d'' (symbolic, along the flow under
    that thrust, the inner states flowing too) against central differences of phi_d
    and phi_d' along a simulated figure-eight (ideal actuators; the sliding mode with
    smooth switching, as a chattering thrust has no central difference)."""
    from quadctl.controllers.base import REF_CHANNELS, RefView
    from quadctl.controllers.position import AXES

    tr = figure_eight(warmup=2.0)
    inner = qc.PID() if law == "PID" else qc.SlidingMode(switching="tanh")
    ctrl = PositionController(inner, altitude="inner")
    r = qc.simulate(MODEL, ctrl, tr.scenario(t_final=3.5, dt=1e-3))
    f = ctrl.attitude_function(MODEL)
    k, p = ctrl.gains.to_vector(), P.to_vector()

    def ref(t):
        R = np.zeros((len(REF_CHANNELS), RefView.ORDERS))
        for o in range(RefView.ORDERS):
            for c, v in zip(AXES, tr(np.array([t]), o)[0]):
                R[REF_CHANNELS.index(c.state), o] = v
        return R

    h = 1e-3
    for i in range(500, 3500, 500):
        A = [np.array(f(r.x[j], r.xc[j, :3], ref(r.t[j]), k, p, r.xc[j, 3:])[0])
             for j in (i - 1, i, i + 1)]
        d1 = (A[2][:, 0] - A[0][:, 0]) / (2 * h)
        d2 = (A[2][:, 1] - A[0][:, 1]) / (2 * h)
        np.testing.assert_allclose(A[1][:, 1], d1, atol=2e-4 + 1e-3 * np.abs(d1).max())
        np.testing.assert_allclose(A[1][:, 2], d2, atol=5e-3 + 1e-2 * np.abs(d2).max())
