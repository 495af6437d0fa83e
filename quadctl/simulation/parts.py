"""The closed loop's built-in stages (the :mod:`quadctl.stages` contract).

=====================  =====================  ===============================  =========
stage                  reads                  writes                           states
=====================  =====================  ===============================  =========
:class:`Signals`       --                     ``R`` references, ``d``          --
                                              disturbance
:class:`Integration`   --                     ``dt`` the step, ``bounds`` of   --
                                              the states
:class:`Law`           ``x``, ``R``           ``u`` the command                ``xc``
:class:`Plant`         ``u``, ``d``           ``U`` wrench, ``omega``,         ``x``
                                              ``sat``
:class:`Running`       ``x``, ``R``, ``U``    --                               ``q``
:class:`Sensing`       ``x``                  ``xm`` the measured state        ``sensing``
:class:`Hold`          ``u_new``              ``u`` the applied command        ``hold``
=====================  =====================  ===============================  =========

In a digital loop (``Scenario.control``, :mod:`quadctl.digital`) the law
is discrete: at the samples of its period (every ``N`` steps) it reads the
measured state ``xm`` (:class:`Sensing`: the state ``measurement_delay``
samples old; without a measurement delay the state itself), writes its new
command ``u_new`` and advances its states by ``T f_c``; :class:`Hold`
delays the command by ``delay`` samples and holds it between samples.  The
numbers of the digital loop are the block ``control`` of ``s``: ``steps``
(``N``), ``delay`` and ``measurement_delay`` (in integration steps).  A
discrete law whose expressions call a CasADi Function (the NMPC's RTI) is
evaluated only at its samples: the call is a short-circuit switch on the
sample (:func:`_at_samples`), where an SX ``if_else`` would compute it at
every integration step.

The law is sampled when the scenario holds its command
(``Scenario.sample_and_hold``): its command is computed at the sample and
held over the RK4 step, while its own states integrate continuously.  The
numbers: ``k`` holds the gains (block ``gains``), ``p`` the plant's
parameters (block ``plant``) and ``pc`` the controller's (``design``), ``s`` the
scenario's references (``ref_phi`` ...), disturbances (``dist0`` ...), the
step (``dt``), the state bounds (``bounds``) and the cost's weights
(``weights``), in that order.
"""

from __future__ import annotations

import casadi as ca

from .. import _compile
from ..channels import channel as _channel
from ..channels import POSITION_CHANNELS as _POSITION
from ..channels import channels as _channels
from ..controllers.base import REF_CHANNELS, Controller, RefView
from ..costs import COST_STATES, Cost
from ..digital import DigitalLoop
from ..model import DISTURBANCE_NAMES, QuadrotorModel
from ..params import PARAM_NAMES
from ..scenarios import Scenario
from ..sensors import N_INITIAL
from ..sensors.noise import normals as _normals
from ..stages import DelayLine, Stage, StageOutput

__all__ = ["Signals", "Integration", "Law", "Plant", "Running", "Sensing", "Hold", "Noise",
           "Truth", "SensorStage", "EstimatorStage", "ORDERS", "CONTROL_NUMBERS"]

_XYZ = tuple(sorted(_channels(_POSITION), key=lambda c: "xyz".index(c.state)))
"""The position channels in inertial order x, y, z (their states and rates)."""

CONTROL_NUMBERS = ("steps", "delay", "measurement_delay")
"""The block ``control`` of a digital loop's scenario numbers (in integration steps)."""


def _control(numbers):
    c = numbers["control"]
    return c[0], c[1], c[2]


def _fires(sample, steps, offset=0):
    """1 at the samples ``k`` with ``k + offset`` a multiple of ``steps``."""
    return ca.fmod(sample + offset, steps) == 0

_WEIGHTS = tuple(f"w_{c}" for c in COST_STATES) + ("effort",)
"""The entries of a cost's :meth:`~quadctl.costs.Cost.weight_vector`."""

_TILT = (_channel("roll").state, _channel("pitch").state)
"""The states of the tilt limit (roll and pitch)."""

ORDERS = RefView.ORDERS
"""Orders of the references handed to the laws (the value and four derivatives)."""


class Signals(Stage):
    """The scenario's references (with their time derivatives, by AD in ``t``) and
    its disturbance, as functions of time and of the scenario's numbers."""

    name = "scenario"
    writes = ("R", "d")

    def __init__(self, scenario: Scenario):
        self.refs = tuple(scenario.references[c] for c in REF_CHANNELS)
        self.dists = tuple(scenario.disturbances)
        self.wind = scenario.wind

    def numbers(self):
        out = [("s", f"ref_{c}", r.n_params) for c, r in zip(REF_CHANNELS, self.refs)]
        out += [("s", f"dist{i}", 3) for i in range(len(self.dists))]
        if self.wind is not None:
            out.append(("s", "wind", self.wind.n_params))
        return tuple(out)

    def build(self, t, x, signals, numbers):
        rows = []
        for c, r in zip(REF_CHANNELS, self.refs):
            e = r.expression(t, numbers[f"ref_{c}"])
            ders = [e]
            for _ in range(ORDERS - 1):
                ders.append(ca.jacobian(ders[-1], t))
            rows.append(ca.horzcat(*ders))
        d = ca.SX.zeros(len(DISTURBANCE_NAMES))
        for i, dist in enumerate(self.dists):
            j = DISTURBANCE_NAMES.index(dist.channel)
            d[j] = d[j] + dist.expression(t, numbers[f"dist{i}"])
        if self.wind is not None:
            w = self.wind.expression(t, numbers["wind"])
            j = DISTURBANCE_NAMES.index("wx")
            for k in range(3):
                d[j + k] = d[j + k] + w[k]
        return StageOutput(signals={"R": ca.vertcat(*rows), "d": d})


class Integration(Stage):
    """The integrator's numbers: the step ``dt`` [s] and the absolute-value bound
    of each plant state (the scenario's ``bounds``; the finiteness rule ends a
    run outside them).  Numbers, not structure: one compiled loop serves
    every step size."""

    name = "integration"
    writes = ("dt", "bounds")

    def __init__(self, model: QuadrotorModel):
        self._states = tuple(model.state_names)  # the bounds are on the states of eq 3.25
        self._cosines = model.attitude != "euler"
        if self._cosines:
            self.writes = ("dt", "bounds", "tilt_cosines")

    def numbers(self):
        out = (("s", "dt", 1), ("s", "bounds", self._states))
        if self._cosines:  # cos of the roll and pitch bounds: the tilt test without atan2
            out += (("s", "tilt_cosines", _TILT),)
        return out

    def build(self, t, x, signals, numbers):
        out = {"dt": numbers["dt"], "bounds": numbers["bounds"]}
        if self._cosines:
            out["tilt_cosines"] = numbers["tilt_cosines"]
        return StageOutput(signals=out)


class Law(Stage):
    """A :class:`~quadctl.controllers.base.Controller`: ``u = h(x, xc, R, k, pc)``,
    ``xc' = f_c(x, xc, R, k, pc)``.

    With ``digital`` (a :class:`~quadctl.digital.DigitalLoop`) it is
    discrete: it reads the measured state ``xm`` if ``measured``, writes
    ``u_new`` and steps ``xc <- xc + T f_c`` at its samples."""

    name = "law"
    state_signal = "xc"
    reads = ("x", "R")
    writes = ("u",)

    def __init__(self, controller: Controller, model: QuadrotorModel, sampled: bool = False,
                 digital: DigitalLoop | None = None):
        self.controller, self.model = controller, model
        self.state_names = tuple(controller.state_names)
        self.sampled = bool(sampled)
        self.digital = digital
        if digital is not None:
            self.sampled = self.discrete = True
            self._state = "xm" if digital.measurement_delay > 0 else "x"
            if digital.estimator is not None:
                self._state = "xhat"
            self.reads = (self._state, "R", "sample", "dt")
            self.writes = ("u_new",)
        self._gains = tuple(controller.gains_type.names())
        if digital is None and controller.discrete_law:
            raise ValueError(f"{type(controller).__name__} is a discrete law (its states are "
                             f"updated once per sample): give the scenario "
                             f"control=DigitalLoop(rate)")

    def numbers(self):
        out = (("k", "gains", self._gains), ("pc", "design", PARAM_NAMES))
        if self.digital is not None:
            out += (("s", "control", CONTROL_NUMBERS),)
        return out

    def build(self, t, x, signals, numbers):
        ctrl, m = self.controller, self.model
        xs = signals["x"] if self.digital is None else signals[self._state]
        xin = xs
        estimated = self.digital is not None and self._state == "xhat"
        if m.attitude != "euler" or estimated:  # the law sees the states of eq 3.25, as symbols
            xs = ca.SX.sym("x", m.nx)
        law = ctrl.law(m, xs, x, RefView(signals["R"]), numbers["gains"], numbers["design"])
        u = ca.vec(law.u)
        if u.shape[0] != 4:
            raise ValueError(f"{type(ctrl).__name__}.law returned u of shape {u.shape}")
        nc = len(self.state_names)
        xcd = ca.vec(law.xc_dot) if nc else ca.SX(0, 1)
        if xcd.shape[0] != nc:
            raise ValueError(f"{type(ctrl).__name__}.law returned xc_dot with "
                             f"{xcd.shape[0]} entries for {nc} states")
        if estimated:      # the estimate is in the states of eq 3.25 already
            u, xcd = ca.substitute([u, xcd], [xs], [xin])
        elif m.attitude != "euler":
            u, xcd = m.substitute_published([u, xcd], xs, xin)
        if self.digital is None:
            return StageOutput(derivative=xcd, signals={"u": u})
        steps, _, _ = _control(numbers)
        fire = _fires(signals["sample"], steps)
        period = steps * signals["dt"]
        u, xcd = _at_samples(fire, u, xcd)
        # a discrete law (an NMPC's warm start) gives its next state, not a derivative
        nxt = xcd if ctrl.discrete_law else x + period * xcd
        return StageOutput(update=ca.if_else(fire, nxt, x) if nc else None,
                           signals={"u_new": u})


def _at_samples(fire, u, xcd):
    """A digital law's outputs ``(u, xcd)``, computed only at its samples if they call a
    Function.

    An SX graph has no short-circuit: ``if_else(fire, nxt, x)`` computes both
    branches at every integration step, which for a law made of SX operations
    costs little, but for one calling a CasADi Function (an NMPC's RTI: a QP
    solve) it is the whole price of the loop.  Such a law is wrapped as one
    MX Function, ``if_else(fire, law(args), 0, True)`` (a short-circuit
    switch, never inlined), called from the SX graph as one call node: at the
    samples it is the law, between them zeros (unused there: the hold ignores
    ``u_new``, the law's states keep theirs), so the not-firing branch puts
    no NaN into the graph (an SX ``if_else`` is a multiply-select, ``0 * NaN``
    is NaN).  A law without a Function call keeps its graph as it is.
    """
    out = ca.vertcat(u, xcd)
    args = ca.symvar(out)
    inner = ca.Function("qc_law", args, [out])
    if not _compile.calls_a_function(inner):
        return u, xcd
    a = ca.MX.sym("qc_args", len(args))
    f = ca.MX.sym("qc_fire")
    res = inner.call(ca.vertsplit(a))[0]
    law = ca.Function("qc_law_at_samples", [f, a],
                      [ca.if_else(f, res, ca.MX.zeros(out.shape[0]), True)],
                      {"never_inline": True})
    y = law(fire, ca.vertcat(*args))
    return y[:u.shape[0]], y[u.shape[0]:]


class Plant(Stage):
    """The :class:`~quadctl.model.QuadrotorModel`: the command converted to the
    model's input (with what the controller believes, ``pc``), the actuators
    (limits, saturation) and the dynamics ``x' = f(x, U, omega, p, d)``."""

    name = "plant"
    state_signal = "x"
    reads = ("u", "d")
    writes = ("U", "omega", "sat")

    def __init__(self, model: QuadrotorModel, output: str):
        self.model, self.output = model, output
        self.state_names = tuple(model.integrated_state_names)

    def numbers(self):
        return (("p", "plant", PARAM_NAMES), ("pc", "design", PARAM_NAMES))

    def build(self, t, x, signals, numbers):
        m, p = self.model, numbers["plant"]
        u = m.adapt_command(signals["u"], self.output, numbers["design"])
        U, omega, sat = m.actuate(x, u, p)
        xdot = m.integrated_dynamics(x, U, omega, p, signals["d"],
                                     u=m.apply_input_limits(u, p))
        return StageOutput(derivative=xdot, signals={"U": U, "omega": omega, "sat": sat})


class Running(Stage):
    """The running cost ``q' = L(t, e, U - U_hover, w)`` of a
    :class:`~quadctl.costs.Cost` (``e`` the reference values less the states
    of the channels, ``w`` the cost's weights)."""

    name = "cost"
    state_names = ("cost",)
    state_signal = "q"
    reads = ("x", "R", "U")

    def __init__(self, cost: Cost, model: QuadrotorModel):
        self.cost, self.model = cost, model

    def numbers(self):
        return (("p", "plant", PARAM_NAMES), ("s", "weights", _WEIGHTS))

    def build(self, t, x, signals, numbers):
        xs, R, U = self.model.published_state(signals["x"]), signals["R"], signals["U"]
        P = self.model.param_dict(numbers["plant"])
        # the errors the cost reads: x and y only if it weighs them (else they stay
        # prunable from the cost path)
        e = ca.vertcat(*[R[REF_CHANNELS.index(c.state), 0] - xs[c.index]
                         for c in _channels(self.cost.error_states)])
        dU = U - ca.vertcat(P["mass"] * P["g"], 0, 0, 0)
        return StageOutput(derivative=self.cost.integrand(t, e, dU, numbers["weights"]))


class Sensing(Stage):
    """The measured state of a digital loop: the (integrated) plant state
    ``measurement_delay`` samples old, sampled that long before each of the
    law's samples and kept in a :class:`~quadctl.stages.DelayLine`."""

    name = "sensing"
    state_signal = "sensing"
    reads = ("x", "sample")
    writes = ("xm",)
    sampled = discrete = True

    def __init__(self, model: QuadrotorModel, digital: DigitalLoop):
        names = tuple(model.integrated_state_names)
        self.line = DelayLine(digital.measurement_slots, len(names))
        self.state_names = self.line.names("xm", names)

    def numbers(self):
        return (("s", "control", CONTROL_NUMBERS),)

    def build(self, t, x, signals, numbers):
        steps, _, delay = _control(numbers)
        k = signals["sample"]
        out, nxt = self.line.step(x, signals["x"], k, push=_fires(k, steps, delay), delay=delay)
        return StageOutput(update=nxt, signals={"xm": out})


class Hold(Stage):
    """The zero-order hold and the computation delay of a digital loop: the
    law's command ``u_new`` of each of its samples, applied ``delay`` steps
    later and held until the next one (a :class:`~quadctl.stages.DelayLine`)."""

    name = "hold"
    state_signal = "hold"
    reads = ("u_new", "sample")
    writes = ("u",)
    sampled = discrete = True

    def __init__(self, controller: Controller, digital: DigitalLoop):
        from ..model import _INPUT_NAMES

        names = _INPUT_NAMES[controller.output]
        self.line = DelayLine(digital.command_slots, len(names))
        self.state_names = self.line.names("u", names)

    def numbers(self):
        return (("s", "control", CONTROL_NUMBERS),)

    def build(self, t, x, signals, numbers):
        steps, delay, _ = _control(numbers)
        k = signals["sample"]
        out, nxt = self.line.step(x, signals["u_new"], k, push=_fires(k, steps), delay=delay)
        return StageOutput(update=nxt, signals={"u": out})


class Noise(Stage):
    """The loop's random numbers: ``n`` standard normal deviates per integration
    step from the seeded generator of :mod:`quadctl.sensors.noise` (its two
    states start at the scenario's ``noise_seed`` numbers at sample 0)."""

    name = "noise"
    state_signal = "noise_state"
    state_names = ("noise_s1", "noise_s2")
    reads = ("sample",)
    writes = ("noise",)
    sampled = discrete = True

    def __init__(self, n: int):
        self.n = int(n)

    def numbers(self):
        return (("s", "noise_seed", 2),)

    def build(self, t, x, signals, numbers):
        first = signals["sample"] == 0
        seed = numbers["noise_seed"]
        s = (ca.if_else(first, seed[0], x[0]), ca.if_else(first, seed[1], x[1]))
        z, nxt = _normals(s, self.n)
        return StageOutput(update=ca.vertcat(*nxt), signals={"noise": ca.vertcat(*z)})


class Truth(Stage):
    """The time integrals of what the IMU measures, the body rates and the
    specific force ``R^T (a + g e3)`` (``+g`` up at rest), integrated with the
    plant: an IMU sample is their mean over its period (the delta-angle and
    delta-velocity an IMU reports)."""

    name = "truth"
    state_signal = "imu_integral"
    state_names = ("int_wx", "int_wy", "int_wz", "int_fx", "int_fy", "int_fz")
    reads = ("x", "u", "d")

    def __init__(self, model: QuadrotorModel, output: str):
        self.model, self.output = model, output

    def numbers(self):
        return (("p", "plant", PARAM_NAMES), ("pc", "design", PARAM_NAMES))

    def build(self, t, x, signals, numbers):
        m, p, x = self.model, numbers["plant"], signals["x"]
        xs = m.published_state(x)
        u = m.adapt_command(signals["u"], self.output, numbers["design"])
        U, omega, _ = m.actuate(x, u, p)
        xdot = m.integrated_dynamics(x, U, omega, p, signals["d"],
                                     u=m.apply_input_limits(u, p))
        names = m.integrated_state_names
        a = ca.vertcat(*[xdot[names.index(c.rate)] for c in _XYZ])
        g = m.param_dict(p)["g"]
        f = ca.mtimes(_rotation(m, x, xs).T, a + ca.vertcat(0, 0, g))
        return StageOutput(derivative=ca.vertcat(m.body_rates(xs), f))


def _rotation(m: QuadrotorModel, x, xs):
    from ..model import rotation_from_quaternion, rotation_matrix

    if m.attitude != "euler":
        names = m.integrated_state_names
        return rotation_from_quaternion(ca.vertcat(*[x[names.index(n)]
                                                     for n in ("qw", "qx", "qy", "qz")]))
    return rotation_matrix(xs[0], xs[2], xs[4])


class SensorStage(Stage):
    """One sensor of :mod:`quadctl.sensors` as a discrete stage: its noise is the
    slice ``offset:offset + n_normals`` of the loop's deviates.  Its truth:
    for the IMU the integrals of :class:`Truth` and, for its first sample, the
    body rates and the hover specific force ``(0, 0, g)`` (before ``t = 0``
    the vehicle is taken to hover); for the position sensor and the
    altimeter the position."""

    sampled = discrete = True

    def __init__(self, key: str, sensor, offset: int, model: QuadrotorModel):
        self.key, self.sensor, self.offset, self.model = key, sensor, int(offset), model
        self.name = f"sensor_{key}"
        self.state_signal = f"sensor_{key}_state"
        self.state_names = tuple(sensor.state_names())
        self.reads = ("x", "noise", "sample") + (
            ("imu_integral",) if sensor.truth == "imu_truth" else ())
        self.writes = (f"meas_{key}", f"meas_{key}_sample")

    def numbers(self):
        return (("s", self.name, tuple(self.sensor.numbers())), ("p", "plant", PARAM_NAMES))

    def _truth(self, signals, numbers):
        m = self.model
        xs = m.published_state(signals["x"])
        if self.sensor.truth == "imu_truth":
            g = m.param_dict(numbers["plant"])["g"]
            return {"now": ca.vertcat(m.body_rates(xs), 0, 0, g),
                    "integral": signals["imu_integral"]}
        pos = ca.vertcat(*[xs[c.index] for c in _XYZ])
        return pos if self.sensor.truth == "position" else pos[2]

    def build(self, t, x, signals, numbers):
        nums = dict(zip(self.sensor.numbers(), ca.vertsplit(numbers[self.name])))
        z = signals["noise"][self.offset:self.offset + self.sensor.n_normals()]
        out, nxt, at = self.sensor.build(self._truth(signals, numbers), x, z, signals["sample"],
                                         nums)
        return StageOutput(update=nxt, signals={f"meas_{self.key}": out,
                                                f"meas_{self.key}_sample": at})


class EstimatorStage(Stage):
    """An estimator of :mod:`quadctl.estimators` as a discrete stage running at the
    control rate: it writes ``xhat``, the estimated states of eq 3.25 (rotor
    speeds, where the model has them, measured exactly), and its outputs."""

    name = "estimator"
    state_signal = "estimator_state"
    sampled = discrete = True

    def __init__(self, model: QuadrotorModel, digital: DigitalLoop):
        self.model, self.est = model, digital.estimator
        self.keys = tuple(n for n, _ in digital.sensors.parts())
        self.state_names = tuple(self.est.state_names())
        self.reads = ("x", "sample", "dt") + tuple(
            r for k in self.keys for r in (f"meas_{k}", f"meas_{k}_sample"))
        self.writes = ("xhat", "estimator_outputs")

    def numbers(self):
        return (("s", "control", CONTROL_NUMBERS), ("s", "estimator", tuple(self.est.numbers())),
                ("s", "estimator_initial", N_INITIAL), ("pc", "design", PARAM_NAMES))

    def build(self, t, x, signals, numbers):
        m = self.model
        steps = _control(numbers)[0]
        k = signals["sample"]
        meas = {}
        for key in self.keys:
            meas[key] = signals[f"meas_{key}"]
            meas[f"{key}_sample"] = signals[f"meas_{key}_sample"]
        nums = dict(zip(self.est.numbers(), ca.vertsplit(numbers["estimator"])))
        truth = m.published_state(signals["x"])
        g = m.param_dict(numbers["design"])["g"]
        est, nxt, extra = self.est.build(m, x, meas, k, _fires(k, steps), steps * signals["dt"],
                                         nums, truth[:12], numbers["estimator_initial"], g)
        xhat = ca.vertcat(est, truth[12:]) if m.nx > 12 else est
        self.extra_names = {b: names for b, (_, names) in extra.items()}
        outs = ca.vertcat(*[ca.vec(e) for e, _ in extra.values()]) if extra else ca.SX(0, 1)
        return StageOutput(update=nxt, signals={"xhat": xhat, "estimator_outputs": outs})
