"""Tests for quadctl.controllers.pid: every reading option against a hand-derived law.

The oracle is eqs 4.6-4.10 typed below with numpy, one reading at a time
(``U = Kp e + Ki int(e) + Kd e'`` with ``e = r - y`` and the option's change
written out by hand), evaluated at random states, controller states,
references, gains and parameters, against the CasADi law the simulator
uses.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import quadctl as qc
from quadctl.controllers.base import REF_CHANNELS, RefView
from quadctl.controllers.pid import PID, READING_OPTIONS, PIDGains
from quadctl.model import QuadrotorModel
from quadctl.params import QuadrotorParams

DEG = 180.0 / math.pi
# (gain prefix, state index in x, input index in U) of eqs 4.8, 4.9, 4.10, 4.7
LOOPS = (("roll", 0, 1), ("pitch", 2, 2), ("yaw", 4, 3), ("altitude", 6, 0))
MODEL = QuadrotorModel()


def hand_law(x, xc, R, g: PIDGains, P: QuadrotorParams, *, loop_output="acceleration", b3="1/Izz",
             gravity="tilt", derivative="error", form="parallel", error_units="rad",
             xf=None):
    """Eqs 4.7-4.10 in negative feedback, with one reading's change typed by hand."""
    U = np.zeros(4)
    for i, (ch, ix, iu) in enumerate(LOOPS):
        row = REF_CHANNELS.index(("phi", "theta", "psi", "z")[i])
        e = R[row, 0] - x[ix]
        ed = R[row, 1] - x[ix + 1] if derivative == "error" else -x[ix + 1]
        if xf is not None:
            ed = xf[i]
        kp, ki, kd = (getattr(g, f"{ch}_{t}") for t in ("kp", "ki", "kd"))
        unit = DEG if (error_units == "deg" and ch != "altitude") else 1.0
        if form == "parallel":
            v = kp * unit * e + ki * unit * xc[i] + kd * unit * ed
        else:
            v = kp * unit * (e + ki * xc[i] + kd * ed)
        if loop_output == "acceleration":
            v *= {"roll": P.Ixx / P.arm_length, "pitch": P.Iyy / P.arm_length,
                  "yaw": P.Izz if b3 == "1/Izz" else P.Izz / P.arm_length,
                  "altitude": P.mass}[ch]
        if ch == "altitude":
            if gravity == "constant":
                v += P.mass * P.g
            elif gravity == "tilt":
                v = (v + P.mass * P.g) / max(math.cos(x[0]) * math.cos(x[2]), 0.2)
        U[iu] = v
    return U


def random_case(rng):
    x = rng.uniform(-0.6, 0.6, 12)
    x[6] += 3.0
    xc = rng.uniform(-0.3, 0.3, 4)
    R = np.zeros((len(REF_CHANNELS), RefView.ORDERS))
    R[:4, :2] = rng.uniform(-0.5, 0.5, (4, 2))
    R[3, 0] += 4.0
    gains = PIDGains(**{n: float(v) for n, v in
                        zip(PIDGains.names(), rng.uniform(0.5, 50.0, len(PIDGains.names())))})
    ixx, iyy = rng.uniform(5e-3, 1e-2), rng.uniform(5e-3, 1e-2)
    P = QuadrotorParams(mass=rng.uniform(0.4, 1.0), Ixx=ixx, Iyy=iyy,
                        Izz=rng.uniform(0.5, 1.0) * (ixx + iyy),   # a rigid body
                        arm_length=rng.uniform(0.15, 0.3))
    return x, xc, R, gains, P


def law_output(ctrl, x, xc, R, gains, P):
    f = ctrl.law_function(MODEL)
    u, xcd = f(x, xc, R, gains.to_vector(), P.to_vector())
    return np.asarray(u).ravel(), np.asarray(xcd).ravel()


READINGS = [
    {},                                              # quadctl's PID (acceleration output, tilt)
    {"loop_output": "wrench"},                       # eqs 4.7-4.10 as printed
    {"loop_output": "acceleration", "b3": "l/Izz"},
    {"gravity": "constant"},
    {"gravity": "none"},
    {"loop_output": "acceleration", "gravity": "none"},
    {"derivative": "measurement"},
    {"form": "ideal"},
    {"error_units": "deg"},
    {"loop_output": "acceleration", "form": "ideal", "error_units": "deg", "gravity": "constant"},
]


@pytest.mark.parametrize("opts", READINGS, ids=lambda o: ",".join(f"{k}={v}" for k, v in
                                                                    o.items()) or "default")
def test_reading_equals_hand_derived_law(opts):
    rng = np.random.default_rng(12)
    for _ in range(5):
        x, xc, R, gains, P = random_case(rng)
        u, xcd = law_output(PID(gains, **opts), x, xc, R, gains, P)
        np.testing.assert_allclose(u, hand_law(x, xc, R, gains, P, **opts), rtol=1e-12,
                                   atol=1e-12)
        # the integrators integrate the error in SI units whatever the reading
        np.testing.assert_allclose(xcd, [R[REF_CHANNELS.index(s), 0] - x[ix] for s, (_, ix, _)
                                         in zip(("phi", "theta", "psi", "z"), LOOPS)])


@pytest.mark.parametrize("derivative", READING_OPTIONS["derivative"])
def test_filtered_derivative_uses_the_filter_state(derivative):
    """derivative_filter=N: the derivative term is the filter state, and the
    filter state moves at N (raw derivative - filter state)."""
    rng = np.random.default_rng(3)
    x, xc, R, gains, P = random_case(rng)
    xf = rng.uniform(-1, 1, 4)
    ctrl = PID(gains, derivative=derivative, derivative_filter=100.0,
               loop_output="acceleration")
    u, xcd = law_output(ctrl, x, np.r_[xc, xf], R, gains, P)
    np.testing.assert_allclose(u, hand_law(x, xc, R, gains, P, derivative=derivative,
                                           loop_output="acceleration", xf=xf), rtol=1e-12)
    raw = [(R[REF_CHANNELS.index(s), 1] if derivative == "error" else 0.0) - x[ix + 1]
           for s, (_, ix, _) in zip(("phi", "theta", "psi", "z"), LOOPS)]
    np.testing.assert_allclose(xcd[4:], 100.0 * (np.array(raw) - xf), rtol=1e-12)


def test_acceleration_output_makes_the_gains_acceleration_gains():
    """Physical check of loop_output="acceleration": on the plant, the roll
    loop's closed loop is phi'' = -Kp phi - Kd phi' (gains in 1/s^2, 1/s),
    whatever the inertia: a 15-degree roll with Kp = 4, Kd = 4 (critically
    damped, double pole at -2) follows phi(t) = phi0 (1 + 2t) exp(-2t)."""
    g = PIDGains.preset("apso").replace(roll_kp=4.0, roll_ki=0.0, roll_kd=4.0)
    sc = qc.Scenario(x0={"phi": math.radians(15), "z": 3.0}, references={"phi": 0.0},
                     t_final=3.0)
    t = np.linspace(0, 3.0, 3001)
    expected = math.radians(15) * (1 + 2 * t) * np.exp(-2 * t)
    for inertia in (7.5e-3, 3e-2):
        params = QuadrotorParams(Ixx=inertia, Iyy=inertia)
        model = QuadrotorModel(params=params, ideal_actuators=True)
        r = qc.simulate(model, PID(g, loop_output="acceleration"), sc)
        # pitch and yaw rest, so the coupling terms vanish: RK4's error only
        np.testing.assert_allclose(r["phi"], expected, atol=1e-8)


def test_derivative_forms_agree_on_constant_references():
    """The study's references are constant (r' = 0), so the derivative on the
    error and on the measurement give the same run (the reading study scores
    one of them)."""
    model = QuadrotorModel(ideal_actuators=True)
    sc = qc.Scenario.tilt(15, t_final=1.0)
    a = qc.simulate(model, PID.preset("trial_and_error", loop_output="acceleration"), sc)
    b = qc.simulate(model, PID.preset("trial_and_error", loop_output="acceleration",
                                      derivative="measurement"), sc)
    np.testing.assert_allclose(a.x, b.x, atol=1e-12)


def test_structure_key_has_every_option():
    base = PID()
    seen = {base.structure_key()}
    for name, values in READING_OPTIONS.items():
        for v in values:
            if getattr(base, name) == v:
                continue
            opts = {name: v}
            if name == "b3":
                opts["loop_output"] = "acceleration"
            if name == "filter_start":
                opts["derivative_filter"] = 100.0
            k = PID(**opts).structure_key()
            assert k not in seen, opts
            seen.add(k)
    assert PID(derivative_filter=50.0).structure_key() not in seen
    assert PID(derivative_filter=100.0).structure_key() not in seen
    assert PID(loop_output="acceleration").readings()["loop_output"] == "acceleration"


def test_reading_validation():
    for name in READING_OPTIONS:
        with pytest.raises(ValueError, match=name):
            PID(**{name: "nonsense"})
    with pytest.raises(ValueError, match="b3"):
        PID(loop_output="wrench", b3="l/Izz")   # meaningless with the wrench output
    with pytest.raises(ValueError, match="filter_start"):
        PID(filter_start="zero")             # no filter, no filter state
    combos = list(itertools.product(*READING_OPTIONS.values()))
    assert len(combos) == 2 * 2 * 3 * 2 * 2 * 2 * 2


@pytest.mark.parametrize("derivative", READING_OPTIONS["derivative"])
def test_filter_start_sets_the_initial_filter_state(derivative):
    """filter_start: "steady" starts the filter at the raw derivative (no
    transient); "zero" starts the filtered signal at 0, so the derivative
    estimate N (sig - x_f) starts at N sig(0), sig = r - y (error) or -y."""
    rng = np.random.default_rng(8)
    x0 = rng.uniform(-0.5, 0.5, 12)
    x0[6] += 3.0
    ref0 = {c: tuple(rng.uniform(-0.5, 0.5, 4)) for c in ("phi", "theta", "psi", "z", "x", "y")}
    N = 40.0
    idx = (0, 2, 4, 6)
    names = ("phi", "theta", "psi", "z")
    err = derivative == "error"
    steady = PID(derivative=derivative, derivative_filter=N).initial_state(x0, ref0)
    zero = PID(derivative=derivative, derivative_filter=N,
               filter_start="zero").initial_state(x0, ref0)
    np.testing.assert_allclose(steady[4:], [(ref0[n][1] if err else 0.0) - x0[i + 1]
                                            for n, i in zip(names, idx)])
    np.testing.assert_allclose(zero[4:], [N * ((ref0[n][0] if err else 0.0) - x0[i])
                                          for n, i in zip(names, idx)])
    assert not zero[:4].any() and not steady[:4].any()


def test_filter_start_zero_is_simulinks_pid_block():
    """filter_start="zero" reproduces Simulink's PID block with its default
    initial conditions (integrator and filter at 0), written out by hand:
    roll on ideal actuators with the acceleration output, phi'' = Kp e +
    Ki int(e) + Kd N (e - x), x' = N (e - x), x(0) = 0, e = -phi, integrated
    by scipy.  (Pitch and yaw rest at 0, so the coupling terms vanish.)"""
    from scipy.integrate import solve_ivp

    kp, ki, kd, N = 6.0, 1.1, 4.5, 100.0
    g = PIDGains.preset("trial_and_error").replace(roll_kp=kp, roll_ki=ki, roll_kd=kd)
    phi0 = math.radians(15)
    sc = qc.Scenario(x0={"phi": phi0, "z": 3.0}, references={"phi": 0.0, "z": 3.0},
                     t_final=2.0)
    model = QuadrotorModel(ideal_actuators=True)
    r = qc.simulate(model, PID(g, loop_output="acceleration", derivative_filter=N,
                               filter_start="zero"), sc)

    def f(t, y):
        phi, dphi, ie, xs = y
        e = -phi
        return [dphi, kp * e + ki * ie + kd * N * (e - xs), e, N * (e - xs)]

    sol = solve_ivp(f, (0, 2.0), [phi0, 0.0, 0.0, 0.0], t_eval=r.t, method="Radau",
                    rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r["phi"], sol.y[0], atol=2e-6)
    # the kick: the steady start gives a different, slower first 0.1 s
    s = qc.simulate(model, PID(g, loop_output="acceleration", derivative_filter=N), sc)
    assert abs(s["phi"][100] - r["phi"][100]) > 1e-2
