"""The closed loop: one builder of model + controller (+ scenario structure).

:func:`closed_loop` (or :class:`ClosedLoop`) composes a
:class:`~quadctl.model.QuadrotorModel` and a
:class:`~quadctl.controllers.base.Controller` into the closed-loop vector
field ``F(z, r, k, p, pc, d)``: ``z = [x, xc]`` the plant and controller
states, ``r`` the references with their time derivatives, ``k`` the gains,
``p`` the plant parameters, ``pc`` the parameters the controller believes
in and ``d`` the disturbance.  The parts are stages
(:mod:`quadctl.stages`, :mod:`quadctl.simulation.parts`): the scenario's
signals, the law, the plant, the running cost, composed by one
:class:`~quadctl.stages.Composition`.  Everything that needs the closed
loop is derived from that one composition:

* the rolls behind :func:`~quadctl.simulate`,
  :func:`~quadctl.simulate_batch` and :func:`~quadctl.evaluate_cost`
  (:mod:`quadctl.simulation.rolls`: one RK4 step, rolled by a compiled C
  loop whose horizon is an argument, or by CasADi's VM);
* :meth:`ClosedLoop.linearize`, the Jacobian linearization of the whole
  closed loop (a labelled python-control ``StateSpace``) about
  :meth:`ClosedLoop.equilibrium`;
* :meth:`ClosedLoop.as_iosystem`, the closed loop as a python-control
  ``NonlinearIOSystem``.

The rolled vectors have named layouts (:class:`~quadctl.layout.Layout`):
:attr:`ClosedLoop.state_layout` (``x, xc, q, alive, step``),
:attr:`ClosedLoop.output_layout` (``u, wrench, omega, saturated,
references, disturbance``) and :attr:`ClosedLoop.scenario_layout` (the
numbers ``s``); everything that reads them does so by name.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping
from functools import cached_property

import casadi as ca
import numpy as np

from .. import _compile
from .._iosys import nlsys
from .._validate import named_vector
from ..channels import channel as _channel
from ..controllers.base import REF_CHANNELS, Controller
from ..costs import Cost, get_cost
from ..layout import Layout
from ..model import _INPUT_NAMES, DISTURBANCE_NAMES, STATE_NAMES, QuadrotorModel
from ..params import PARAM_NAMES
from ..scenarios import Scenario
from ..stages import GROUPS, Composition
from ._args import believed_params, check_model_controller, gain_matrix, param_list
from .parts import (ORDERS, EstimatorStage, Hold, Integration, Law, Noise, Plant, Running,
                    SensorStage, Sensing, Signals, Truth)
from .rolls import FoldRoll, TrajRoll
from .step import needed_states, rk4_step

__all__ = ["ClosedLoop", "closed_loop", "clear_cache"]

_ORDERS = ORDERS
_TILT = (_channel("roll").state, _channel("pitch").state)
"""The plant states whose ``|value|`` must stay below 90 degrees (the Euler singularity)."""


def _tilt(model: QuadrotorModel) -> tuple:
    """The integrated states the 90-degree rule reads: roll and pitch of an
    Euler-angle model; the quaternion's attitude states otherwise."""
    return _TILT if model.attitude == "euler" else ("qw", "qx", "qy", "qz")

_OUTPUT_NAMES = {
    "wrench": tuple(f"wrench_{n}" for n in _INPUT_NAMES["wrench"]),
    "omega": tuple(f"{n}_actual" for n in _INPUT_NAMES["rotor_speed"]),
    "saturated": tuple(f"saturated{i}" for i in range(1, 5)),
    "references": tuple(f"ref_{c}" for c in REF_CHANNELS),
    "disturbance": DISTURBANCE_NAMES,
}
"""Entry names of the output blocks (the law's command ``u`` is named by its output)."""


class _Structure:
    """Everything built once per closed-loop structure (cached by :func:`closed_loop`):
    the composition, its layouts, and the steps and rolls, each built on first use."""

    def __init__(self, model: QuadrotorModel, controller: Controller, scenario: Scenario,
                 cost: Cost):
        self.model, self.controller, self.cost_key = model, controller, cost.structure_key()
        self.hold = bool(scenario.sample_and_hold)
        self.bounded = tuple(sorted(scenario.bounds))
        # in the order of the state vector [x, xc, q] and of the scenario numbers
        digital = self.digital = scenario.control
        stages = [Signals(scenario), Integration(model), Plant(model, controller.output),
                  Law(controller, model, self.hold, digital=digital), Running(cost, model)]
        self.sensor_keys = ()
        if digital is not None:  # the hold and delay of the command (after the cost's state)
            stages.append(Hold(controller, digital))
            if digital.measurement_delay > 0:
                stages.append(Sensing(model, digital))
            if digital.sensors is not None:
                parts = digital.sensors.parts()
                self.sensor_keys = tuple(k for k, _ in parts)
                stages += [Noise(digital.sensors.n_normals()), Truth(model, controller.output)]
                offset = 0
                for key, sensor in parts:
                    stages.append(SensorStage(key, sensor, offset, model))
                    offset += sensor.n_normals()
                est = EstimatorStage(model, digital)
                stages.append(est)
        comp = self.comp = Composition(stages)
        sig = comp.signals
        self.numbers = {g: comp.layout(g) for g in GROUPS}
        self.ref_fn = ca.Function("qc_ref", [comp.t, comp.group("s")], [sig["R"]],
                                  ["t", "s"], ["R"])
        self._outputs = [("u", sig["u"], _INPUT_NAMES[controller.output])] + [
            (b, e, _OUTPUT_NAMES[b]) for b, e in (
                ("wrench", sig["U"]), ("omega", sig["omega"]), ("saturated", sig["sat"]),
                ("references", sig["R"][:, 0]), ("disturbance", sig["d"]))]
        if model.attitude != "euler":  # the states of eq 3.25, as the law read them
            self._outputs.append(("state", model.published_state(sig["x"]),
                                  model.state_names))
        if digital is not None and digital.sensors is not None:
            for key, sensor in digital.sensors.parts():
                self._outputs.append((f"meas_{key}", sig[f"meas_{key}"], sensor.names))
            self._outputs.append(("estimate", sig["xhat"],
                                  tuple(f"{n}_hat" for n in model.state_names)))
            extra = sig["estimator_outputs"]
            i = 0
            for block, names in est.extra_names.items():
                self._outputs.append((block, extra[i:i + len(names)], names))
                i += len(names)
            imu_states = digital.sensors.imu.state_names()
            gm, rw = ([imu_states.index(n) for n in imu_states if f"_bias_{kind}_" in n]
                      for kind in ("gm", "rw"))
            bias = sig["sensor_imu_state"]
            self._outputs.append(("imu_bias", bias[gm] + bias[rw],
                                  tuple(f"{n}_bias" for n in digital.sensors.imu.names)))
        self._checked = [sig["u"], sig["R"][:, 0], sig["d"]]
        self._lock = threading.RLock()
        self._special: dict = {}

    def _step(self, keep=None, outputs=True):
        sig = self.comp.signals
        m = self.model
        publish = None
        if m.attitude != "euler":
            # the bounds of the published states that can bind; roll and pitch by
            # their cosines (|phi| < b <=> cos(phi) > cos(b), see scenario_vector)
            entries = [m.state_names.index(n) for n in self.bounded if n not in _TILT]
            cosines = sig["tilt_cosines"]
            publish = (m.published_state, entries, lambda s: m.tilt_within(s, cosines))
        return rk4_step(self.comp, checked=self._checked, dt=sig["dt"],
                        bounds=sig["bounds"], bounded="x",
                        outputs=self._outputs if outputs else None, keep=keep,
                        publish=publish)

    @cached_property
    def traj_step(self):
        """The step of every state, with the outputs of each sample."""
        return self._step()

    @cached_property
    def cost_step(self):
        """The step of the states a cost, the law or a divergence check can see."""
        lay = self.comp.states
        x = lay["x"]
        m = self.model
        names = m.integrated_state_names
        bounded = {n if n in names else "qw" for n in self.bounded}   # an angle: the attitude
        if "qw" in bounded:
            bounded |= {"qx", "qy", "qz", "p", "q", "r"}
        roots = {lay.entry("cost")} | {x.start + names.index(n)
                                       for n in (*_tilt(m), *bounded)}
        return self._step(keep=needed_states(self.comp, roots), outputs=False)

    @cached_property
    def traj_roll(self) -> TrajRoll:
        st = self.traj_step
        return TrajRoll("qc_traj", st.z, st.numbers, st.z_next, st.z_last, st.y)

    @cached_property
    def cost_roll(self) -> FoldRoll:
        st = self.cost_step
        return FoldRoll("qc_cost", st.z, st.numbers, st.z_next, st.z_last, alive=st.alive,
                        cost=st.state.entry("cost"))

    def specialized_roll(self, P, PC, S) -> FoldRoll:
        """The cost roll with the plant, controller and scenario numbers built in."""
        key = (np.asarray(P, float).tobytes(), np.asarray(PC, float).tobytes(),
               np.asarray(S, float).tobytes())
        with self._lock:
            roll = self._special.get(key)
            if roll is None:
                st = self.cost_step
                k, p, pc, s = st.numbers
                const = ca.DM(np.concatenate([P, PC, S]))
                rest = ca.vertcat(p, pc, s)
                zn = ca.cse(ca.substitute(st.z_next, rest, const))
                zl = ca.cse(ca.substitute(st.z_last, rest, const))
                roll = self._special[key] = FoldRoll(
                    "qc_special", st.z, (k,), zn, zl, alive=st.alive,
                    cost=st.state.entry("cost"))
            return roll


class _Field:
    """The closed-loop vector field with symbolic references and disturbance."""

    def __init__(self, model: QuadrotorModel, controller: Controller):
        model = model.euler_model  # linearizations and equilibria in the states of eq 3.25
        R = ca.SX.sym("R", len(REF_CHANNELS), _ORDERS)
        d = ca.SX.sym("d", len(DISTURBANCE_NAMES))
        comp = Composition([Plant(model, controller.output), Law(controller, model)],
                           inputs={"R": R, "d": d})
        k, p, pc = (comp.group(g) for g in ("k", "p", "pc"))
        z = comp.z
        F = comp.zdot
        r = ca.vec(R)
        self.F = ca.Function("qc_closed_loop", [z, r, k, p, pc, d], [F],
                             ["z", "r", "k", "p", "pc", "d"], ["zdot"])
        self.J = ca.Function("qc_closed_loop_jac", [z, r, k, p, pc, d],
                             [F, ca.jacobian(F, z), ca.jacobian(F, r), ca.jacobian(F, d)],
                             ["z", "r", "k", "p", "pc", "d"], ["zdot", "A", "B", "Bd"])


_CACHE: dict = {}
"""Closed-loop structures by key (see :func:`closed_loop`)."""
_FIELDS: dict = {}
"""Closed-loop vector fields by model and controller structure."""
_CACHE_LOCK = threading.RLock()


def clear_cache() -> None:
    """Forget the closed loops built in this process (the compiled code on disk stays).

    The next :func:`closed_loop` of each structure builds its expressions
    again and loads the compiled code from the disk cache.

    Examples
    --------
    >>> clear_cache()
    """
    with _CACHE_LOCK:
        _CACHE.clear()
        _FIELDS.clear()


class ClosedLoop:
    """A model and a controller in closed loop (see the module docstring).

    Building one is cheap after the first of its structure: the symbolic
    expressions and the rolls are cached by structure (:func:`closed_loop`),
    while the object itself holds the numbers of this loop (the
    controller's gains, the scenario, the cost).  The horizon and the step
    ``dt`` are numbers too: one compiled loop serves every horizon.

    Parameters
    ----------
    model : QuadrotorModel
        The plant (and the controller's design model).
    controller : Controller
        The control law; its gains are the default of :meth:`linearize`,
        :meth:`equilibrium` and :meth:`as_iosystem` (the rolls take gains as
        numbers ``k``).
    scenario : Scenario, optional
        Gives the structure of the references and disturbances (its numbers
        are the input ``s``, see :meth:`scenario_vector`), ``dt`` and the
        horizon of the rolls, the default plant parameters and the default
        operating reference.  Without one, only the vector field
        (:attr:`field`, :meth:`linearize`, :meth:`as_iosystem`) is available.
    cost : Cost or str, optional
        Running cost of the rolls (default: the scenario's
        :attr:`~quadctl.scenarios.Scenario.default_cost`, eq 5.1 integrated
        for an attitude or altitude scenario, the tracking cost for one that
        flies somewhere; eq 5.1 without a scenario); only its
        :meth:`~quadctl.costs.Cost.structure_key` (its kind, and whether it
        weighs ``x`` or ``y`` at all) shapes the code, the weights are in
        ``s``.
    backend : {"auto", "c", "vm"}
        ``"auto"``: compiled C where a compiler works (built in the
        background; meanwhile, small runs go to CasADi's VM), else CasADi's
        VM; ``"c"``: wait for the compiled C; ``"vm"``: CasADi's VM.

    Examples
    --------
    >>> import quadctl as qc
    >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID.preset("apso"))
    >>> cl.state_names[-4:], cl.reference_names[:2], cl.reference_names[6]
    (('int_phi', 'int_theta', 'int_psi', 'int_z'), ('ref_phi', 'ref_theta'), 'ref_phi_d1')
    >>> sys = cl.linearize({"altitude": 4.0})           # about hover at z = 4 m
    >>> poles = sys.poles()
    >>> int((abs(poles) < 1e-9).sum()), bool((poles.real[abs(poles) >= 1e-9] < 0).all())
    (4, True)

    The four poles at zero are the uncontrolled ``x, dx, y, dy``; the
    loops of roll, pitch, yaw and altitude are stable.
    """

    def __init__(self, model: QuadrotorModel, controller: Controller, scenario=None, cost=None,
                 backend: str = "auto"):
        check_model_controller(model, controller)
        if scenario is not None and not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario or None, got {type(scenario).__name__}")
        if scenario is not None and scenario.wind is not None and not model.aerodynamics:
            raise ValueError(
                f"scenario {scenario.name!r} has wind ({type(scenario.wind).__name__}) but the "
                f"model has no aerodynamic terms, so the wind would act on nothing: build the "
                f"model with QuadrotorModel(..., aerodynamics=True) (and drag coefficients: "
                f"cd_x.., k_d, k_z in its params, e.g. Airframe.preset('hummingbird'))")
        if backend not in ("auto", "c", "vm"):
            raise ValueError(f"backend must be 'auto', 'c' or 'vm', got {backend!r}")
        self.model, self.controller, self.scenario = model, controller, scenario
        self.cost = (get_cost(cost) if cost is not None else
                     scenario.default_cost if scenario is not None else Cost.thesis())
        self._backend = backend
        self.nx, self.nc = model.nx, controller.n_states
        self._structure = None
        if scenario is not None:
            key = (model.structure_key(), controller.structure_key(), scenario.structure_key(),
                   self.cost.structure_key())
            with _CACHE_LOCK:
                st = _CACHE.get(key)
                if st is None:
                    st = _CACHE[key] = _Structure(model, controller, scenario, self.cost)
            self._structure = st

    def __repr__(self):
        sc = f", scenario {self.scenario.name!r}" if self.scenario is not None else ""
        return (f"<ClosedLoop {type(self.controller).__name__} on {self.model.actuation} "
                f"model{sc}>")

    # -- what a scenario gives ---------------------------------------------------
    @property
    def structure(self) -> _Structure:
        """The cached structure (composition, steps, rolls) of this loop's scenario."""
        if self._structure is None:
            raise AttributeError("this closed loop has no scenario (only the vector field); "
                                 "build it with closed_loop(model, controller, scenario)")
        return self._structure

    @property
    def backend(self) -> str:
        """``"c"`` if the rolls are compiled to C (a compiler is there and
        ``backend`` is not ``"vm"``), else ``"vm"``."""
        return "vm" if self._backend == "vm" or _compile.compiler() is None else "c"

    @property
    def dt(self) -> float:
        """The scenario's step [s]."""
        return self._scenario(None).dt

    @property
    def N(self) -> int:
        """The scenario's number of steps."""
        return self._scenario(None).n_steps

    @property
    def state_layout(self) -> Layout:
        """The rolled state ``z``: blocks ``x``, ``xc``, ``q`` (the running cost),
        ``alive`` (1, or 0 / -1 once a step was rejected) and ``step`` (the
        sample index)."""
        return self.structure.traj_step.state

    @property
    def output_layout(self) -> Layout:
        """The outputs ``y`` of a sample: ``u`` (the law's command), ``wrench``,
        ``omega``, ``saturated``, ``references`` (values) and ``disturbance``;
        for a quaternion model also ``state``, the states of eq 3.25 (the
        rolled state ``x`` holds the integrated ones)."""
        return self.structure.traj_step.outputs

    @property
    def scenario_layout(self) -> Layout:
        """The scenario's numbers ``s``: ``ref_phi .. ref_y`` (each reference's
        values), ``dist0 ..`` (each disturbance's), ``dt``, ``bounds`` and
        ``weights`` (the cost's)."""
        return self.structure.numbers["s"]

    @property
    def cost_layout(self) -> Layout:
        """The rolled state of :attr:`cost_roll` (the states a cost can see)."""
        return self.structure.cost_step.state

    @property
    def nz(self) -> int:
        """Size of the rolled state."""
        return self.state_layout.size

    @property
    def ny(self) -> int:
        """Outputs per sample."""
        return self.output_layout.size

    @property
    def ns(self) -> int:
        """Size of the scenario's numbers."""
        return self.scenario_layout.size

    @property
    def traj_roll(self) -> TrajRoll:
        """The trajectory roll (:class:`~quadctl.simulation.rolls.TrajRoll`) of the
        step of every state: ``(z0, [k, p, pc, s], N) -> (Z, Y)``."""
        return self.structure.traj_roll

    @property
    def cost_roll(self) -> FoldRoll:
        """The final-state roll (:class:`~quadctl.simulation.rolls.FoldRoll`) of the
        states in :attr:`cost_layout`."""
        return self.structure.cost_roll

    def specialized_roll(self, P, PC, S) -> FoldRoll:
        """:attr:`cost_roll` with the plant, controller and scenario numbers built in.

        For tuning, where only the gains change: the numbers become constants
        of the generated code (zero drag or disturbance terms vanish), so each
        step is cheaper; one compilation per distinct ``(P, PC, S)``.  Its
        only number input is the gains.

        Parameters
        ----------
        P, PC, S : numpy.ndarray
            Plant parameters, controller parameters and scenario numbers
            (:meth:`scenario_vector`).

        Returns
        -------
        FoldRoll
        """
        return self.structure.specialized_roll(P, PC, S)

    @property
    def step(self) -> ca.Function:
        """One RK4 step ``step(z, k, p, pc, s) -> (z_next, y)`` (every state)."""
        return self.structure.traj_roll.step

    @property
    def ref_fn(self) -> ca.Function:
        """``ref_fn(t, s) -> R``: the references and their derivatives (``6 x 5``)."""
        return self.structure.ref_fn

    def cost_positions(self) -> np.ndarray:
        """Where each entry of :attr:`cost_layout` is in :attr:`state_layout`."""
        full, red = self.state_layout, self.cost_layout
        return np.array([full[b].start + full.entries(b).index(n)
                         for b, names in red.blocks for n in names])

    # -- numbers ----------------------------------------------------------------
    def scenario_vector(self, scenario: Scenario, cost: Cost) -> np.ndarray:
        """The numbers ``s`` of a scenario and a cost, as the loop reads them.

        Parameters
        ----------
        scenario : Scenario
            Must have this loop's structure (:meth:`Scenario.structure_key`).
        cost : Cost
            Must have this loop's cost structure
            (:meth:`~quadctl.costs.Cost.structure_key`); its weights are
            used.

        Returns
        -------
        numpy.ndarray
            Shape ``(ns,)``, laid out as :attr:`scenario_layout`: every
            reference's values (channels in ``REF_CHANNELS`` order), every
            disturbance's values, the step ``dt``, the absolute-value bound
            of each state of eq 3.25 (``inf`` where unbounded; pi/2 for
            ``phi`` and ``theta``, the tilt limit: at most that for an
            Euler-angle model, which is singular there, while a quaternion
            model takes the scenario's bound instead, ``inf`` to fly a
            flip) and the cost's
            :meth:`~quadctl.costs.Cost.weight_vector`.
        """
        if not isinstance(cost, Cost):
            raise TypeError(f"cost must be a Cost, got {type(cost).__name__}")
        if cost.structure_key() != self.structure.cost_key:
            raise ValueError(f"cost {cost.name!r} has the structure {cost.structure_key()} "
                             f"(kind, weighs x or y) but this closed loop was built for "
                             f"{self.structure.cost_key}: build the loop with this cost")
        lay = self.scenario_layout
        v = np.zeros(lay.size)
        for c in REF_CHANNELS:
            v[lay[f"ref_{c}"]] = scenario.references[c].values()
        for i, dist in enumerate(scenario.disturbances):
            v[lay[f"dist{i}"]] = dist.values()
        if scenario.wind is not None:
            v[lay["wind"]] = scenario.wind.values()
        v[lay["dt"]] = scenario.dt
        if "control" in lay:
            if scenario.control is None:
                raise ValueError(f"scenario {scenario.name!r} has no digital loop (control=None) "
                                 f"but this closed loop is digital")
            ctl = scenario.control
            v[lay["control"]] = ctl.numbers(scenario.dt)
            if ctl.sensors is not None:
                v[lay["noise_seed"]] = ctl.sensors.seed_pair
                for key, sensor in ctl.sensors.parts():
                    v[lay[f"sensor_{key}"]] = sensor.values(scenario.dt)
                v[lay["estimator"]] = ctl.estimator.values(ctl.sensors, scenario.dt,
                                                           ctl.steps(scenario.dt) * scenario.dt)
                v[lay["estimator_initial"]] = ctl.sensors.initial
        names, euler = self.model.state_names, self.model.attitude == "euler"
        b = np.full(len(names), math.inf)
        for n in _TILT:
            b[names.index(n)] = math.pi / 2
        for n, val in scenario.bounds.items():
            i = names.index(n)
            # the Euler angles' singularity bounds them; a quaternion's tilt limit is a
            # default that a scenario's bound replaces (inf: fly a flip)
            b[i] = min(b[i], val) if euler or n not in _TILT else val
        v[lay["bounds"]] = b
        if "tilt_cosines" in lay:   # |phi| < b <=> cos(phi) > cos(b) for b in (0, pi]
            for i, (n, top) in enumerate(((_TILT[0], math.pi), (_TILT[1], math.pi / 2))):
                bn = b[names.index(n)]
                v[lay["tilt_cosines"].start + i] = math.cos(bn) if bn <= top else -math.inf
        v[lay["weights"]] = cost.weight_vector()
        return v

    def initial_states(self, X0, S) -> np.ndarray:
        """The rolled states ``z`` that start runs at the plant states ``X0``.

        Parameters
        ----------
        X0 : numpy.ndarray
            ``(B, nx)`` plant states.
        S : numpy.ndarray
            The scenario vector (for the references at ``t = 0``).

        Returns
        -------
        numpy.ndarray
            ``(B, nz)``: the plant state, the controller's
            :meth:`~quadctl.controllers.base.Controller.initial_state`, a zero
            cost, ``alive`` 1 (-1 for a sample 0 that is not good: then the
            run ends before its first step, diverged at ``t = 0``) and step
            0.
        """
        lay = self.state_layout
        X0 = np.atleast_2d(np.asarray(X0, dtype=float))
        R = np.asarray(self.ref_fn(0.0, S))
        ref0 = {c: tuple(R[i]) for i, c in enumerate(REF_CHANNELS)}
        Z0 = np.zeros((len(X0), lay.size))
        Z0[:, lay["x"]] = self.model.to_integrated(X0)
        if self.nc:
            Z0[:, lay["xc"]] = np.stack([self.controller.initial_state(x, ref0) for x in X0])
        Z0[:, lay.index("alive")] = 1.0
        Z0[~self._first_samples_ok(Z0, S), lay.index("alive")] = -1.0
        return Z0

    def _first_samples_ok(self, Z0, S) -> np.ndarray:
        """Whether the initial rolled states ``Z0`` (rows) are good samples.

        The test of the rolled loop's new states, applied before the run to
        sample 0 (which no step produces): every entry of ``[x, xc, cost]``
        finite and below ``1e10`` in magnitude, every plant state strictly
        inside its bound in ``S`` (:meth:`scenario_vector`).
        """
        from .step import BIG

        lay, sl = self.state_layout, self.scenario_layout
        Z0 = np.atleast_2d(np.asarray(Z0, dtype=float))
        zc = np.hstack([lay.take(Z0, b) for b in ("x", "xc", "q") if b in lay])
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(zc).all(axis=1) & (np.abs(zc) < BIG).all(axis=1)
            X0 = self.model.to_published(lay.take(Z0, "x"))
            ok &= (np.abs(X0) - sl.take(np.asarray(S, float), "bounds") < 0).all(axis=1)
        return ok

    # -- the vector field ------------------------------------------------------
    @property
    def _field(self) -> _Field:
        key = (self.model.structure_key(), self.controller.structure_key())
        with _CACHE_LOCK:
            f = _FIELDS.get(key)
            if f is None:
                f = _FIELDS[key] = _Field(self.model, self.controller)
        return f

    @property
    def field(self) -> ca.Function:
        """``field(z, r, k, p, pc, d) -> zdot``: the closed-loop vector field."""
        return self._field.F

    @cached_property
    def state_names(self) -> tuple:
        """Plant then controller state names."""
        return tuple(self.model.state_names) + tuple(self.controller.state_names)

    @cached_property
    def reference_names(self) -> tuple:
        """Reference inputs: values, then their derivatives (order 1 to
        ``RefView.ORDERS - 1``), per channel."""
        return tuple(f"ref_{c}" if o == 0 else f"ref_{c}_d{o}"
                     for o in range(_ORDERS) for c in REF_CHANNELS)

    def reference_inputs(self, t, scenario=None) -> np.ndarray:
        """The references and their derivatives of a scenario, as the inputs ``r``.

        Parameters
        ----------
        t : float or array_like
            Times [s].
        scenario : Scenario, optional
            Default: this loop's.

        Returns
        -------
        numpy.ndarray
            Shape ``(len(t), len(reference_names))``.

        Examples
        --------
        >>> import quadctl as qc
        >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15))
        >>> r = cl.reference_inputs([0.0, 10.0])
        >>> float(r[1, cl.reference_names.index("ref_z")])
        4.0
        """
        scenario = self._scenario(scenario)
        t = np.atleast_1d(np.asarray(t, float))
        return np.stack([np.atleast_1d(scenario.references[c](t, o)) * np.ones_like(t)
                         for o in range(_ORDERS) for c in REF_CHANNELS], axis=1)

    def _scenario(self, scenario):
        scenario = self.scenario if scenario is None else scenario
        if not isinstance(scenario, Scenario):
            raise TypeError("a scenario is needed (this closed loop has none): pass "
                            f"scenario=..., got {type(scenario).__name__}")
        return scenario

    # -- numbers of the vector field ------------------------------------------------
    def _numbers(self, gains, params, d):
        """(k, p, pc, d, QuadrotorParams) vectors for the vector field."""
        K = gain_matrix(self.controller, gains)
        if len(K) != 1:
            raise ValueError(f"gains: one gain set expected, got {len(K)}")
        plist = param_list(self.model, self.scenario, params)
        if len(plist) != 1:
            raise ValueError(f"params: one parameter set expected, got {len(plist)}")
        dv = named_vector(d, np.zeros(len(DISTURBANCE_NAMES)), DISTURBANCE_NAMES, "d_op")
        pc = believed_params(self.model, self.controller).to_vector()
        return K[0], plist[0].to_vector(), pc, dv, plist[0]

    def _reference_vector(self, r) -> np.ndarray:
        """``r`` from None (the scenario's final references, or zeros), a
        mapping (channel names, aliases or reference names) or an array of
        6 values or all reference inputs."""
        names = self.reference_names
        nr = len(REF_CHANNELS)
        if r is None:
            v = np.zeros(len(names))
            if self.scenario is not None:
                v[:nr] = self.reference_inputs(self.scenario.t_final)[0, :nr]
            return v
        if isinstance(r, Mapping):
            v = np.zeros(len(names))
            rest = {}
            for key, val in r.items():
                try:
                    c = _channel(key).state
                except (ValueError, TypeError):
                    rest[key] = val
                    continue
                i = REF_CHANNELS.index(c)
                vals = np.atleast_1d(np.asarray(val, dtype=float))
                if vals.ndim != 1 or not 1 <= vals.size <= _ORDERS:
                    raise ValueError(f"r_op[{key!r}] must be a value or up to {_ORDERS} "
                                     f"values (derivatives), got {val!r}")
                for o, x in enumerate(vals):
                    v[o * nr + i] = x
            return named_vector(rest, v, names, "r_op") if rest else \
                named_vector(v, v, names, "r_op")
        a = np.asarray(r, dtype=float).ravel() if not isinstance(r, str) else None
        if a is not None and a.size == nr:
            a = np.concatenate([a, np.zeros(len(names) - nr)])
        return named_vector(a if a is not None else r, np.zeros(len(names)), names, "r_op")

    def equilibrium(self, r_op=None, *, gains=None, params=None, d_op=None) -> np.ndarray:
        """The closed loop's equilibrium at constant references.

        The plant holds the reference values (rates zero; rotor speeds, if
        they are states, and the controller states such as integrators
        solved by Newton's method so that the vector field vanishes).

        Parameters
        ----------
        r_op : mapping or array_like, optional
            Operating references: a dict channel (name or alias) -> value,
            or reference name -> value, or an array of the 6 reference
            values or of all :attr:`reference_names`.  Default: the
            scenario's final references, or zero.
        gains : Gains, dict or array_like, optional
            Default: the controller's gains.
        params : QuadrotorParams, optional
            Plant parameters (default: the scenario's, else the model's).
        d_op : mapping or array_like, optional
            Constant disturbance ``fx .. tz`` [N, N m] (default zero).

        Returns
        -------
        numpy.ndarray
            ``z_eq``, shape ``(nx + nc,)`` in :attr:`state_names` order.

        Raises
        ------
        ValueError
            If no equilibrium exists there (e.g. a nonzero roll reference, or
            derivatives of the references that are not zero).

        Examples
        --------
        >>> import quadctl as qc
        >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID())
        >>> z = cl.equilibrium({"z": 2.0})
        >>> float(z[cl.state_names.index("z")]), float(z[cl.state_names.index("dz")])
        (2.0, 0.0)
        """
        r = self._reference_vector(r_op)
        k, p, pc, d, pobj = self._numbers(gains, params, d_op)
        model, nx, nc = self.model, self.nx, self.nc
        x = np.asarray(model.hover_state(0.0, params=pobj), dtype=float)
        for i, c in enumerate(REF_CHANNELS):
            x[model.state_names.index(c)] = r[i]
        z = np.r_[x, np.zeros(nc)]
        rigid = len(STATE_NAMES)
        free = [i for i in range(nx + nc) if i >= rigid]
        J = self._field.J
        scale = max(1.0, pobj.mass * pobj.g)
        if free:
            for _ in range(30):
                out = J(z, r, k, p, pc, d)
                Fv, Jz = np.array(out[0], dtype=float), np.array(out[1], dtype=float)
                Fv = Fv.ravel()
                if np.linalg.norm(Fv) < 1e-12 * scale:
                    break
                if not (np.isfinite(Fv).all() and np.isfinite(Jz[:, free]).all()):
                    raise ValueError("ClosedLoop.equilibrium: the vector field or its Jacobian "
                                     "is not finite on the way to the equilibrium at these "
                                     "references (a NaN/inf in the model or the law)")
                step = np.linalg.lstsq(Jz[:, free], -Fv, rcond=None)[0]
                z[free] = z[free] + step
                if np.linalg.norm(step) < 1e-14 * max(1.0, np.linalg.norm(z[free])):
                    break
        res = float(np.linalg.norm(np.array(self.field(z, r, k, p, pc, d), dtype=float)))
        if not res <= 1e-6 * scale:
            raise ValueError(
                f"the closed loop has no equilibrium at these references (residual "
                f"{res:.3g}): an equilibrium needs hover (zero roll and pitch references, "
                f"zero reference derivatives) and controller states that can hold it")
        return z

    def linearize(self, r_op=None, z_op=None, *, gains=None, params=None, d_op=None,
                  disturbances: bool = False):
        """Jacobian linearization of the whole closed loop (plant and law).

        ``dz' = A dz + B dr (+ Bd dd)`` in deviation variables about
        ``(z_op, r_op, d_op)``, with CasADi's exact derivatives of
        :attr:`field`.

        Parameters
        ----------
        r_op : mapping or array_like, optional
            Operating references, as :meth:`equilibrium`.
        z_op : mapping or array_like, optional
            Operating state (plant then controller states, or a dict
            state name -> value).  Default: :meth:`equilibrium` at ``r_op``.
        gains, params, d_op
            As :meth:`equilibrium`.
        disturbances : bool
            Also return the disturbance inputs ``fx .. tz`` (after the
            references).

        Returns
        -------
        control.StateSpace
            States and outputs :attr:`state_names` (``C = I``, ``D = 0``),
            inputs :attr:`reference_names` (plus the disturbance names),
            named ``"closed_loop_lin"``.

        Examples
        --------
        >>> import quadctl as qc
        >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID())
        >>> sys = cl.linearize()
        >>> sys.nstates, sys.ninputs == len(cl.reference_names), sys.input_labels[3]
        (16, True, 'ref_z')
        """
        import control

        if not isinstance(disturbances, bool):
            raise TypeError(f"disturbances must be a bool, got {disturbances!r}")
        r = self._reference_vector(r_op)
        k, p, pc, d, _ = self._numbers(gains, params, d_op)
        if z_op is None:
            z = self.equilibrium(r, gains=gains, params=params, d_op=d_op)
        else:
            z = named_vector(z_op, np.zeros(self.nx + self.nc), self.state_names, "z_op")
        _, A, B, Bd = (np.array(v, dtype=float) for v in self._field.J(z, r, k, p, pc, d))
        for name, M, cols in (("A", A, self.state_names), ("B", B, self.reference_names),
                              ("Bd", Bd, DISTURBANCE_NAMES)):
            bad = ~np.isfinite(M)
            if bad.any():  # never hand on a NaN Jacobian (poles, SVDs fail far from here)
                i, j = (int(v) for v in np.argwhere(bad)[0])
                raise ValueError(
                    f"ClosedLoop.linearize: the Jacobian {name} is not finite at this operating "
                    f"point ({int(bad.sum())} entries; d {self.state_names[i]}' / d {cols[j]} "
                    f"is {float(M[i, j])!r}); choose an operating point where the closed loop "
                    f"is differentiable")
        inputs = list(self.reference_names)
        if disturbances:
            B = np.hstack([B, Bd])
            inputs += list(DISTURBANCE_NAMES)
        names = list(self.state_names)
        return control.ss(A, B, np.eye(len(names)), np.zeros((len(names), len(inputs))),
                          states=names, inputs=inputs, outputs=names, name="closed_loop_lin")

    def as_iosystem(self, gains=None, params=None, *, disturbances: bool = False, name=None,
                    **kw):
        """The closed loop as a python-control ``NonlinearIOSystem``.

        Its update function evaluates :attr:`field`.  Inputs are the
        references and their derivatives (:attr:`reference_names`, plus the
        disturbances ``fx .. tz`` if asked for), states and outputs the
        plant's and the controller's (:attr:`state_names`).  The gains and
        the plant parameters are python-control ``params`` (keyed by gain
        name and :data:`~quadctl.params.PARAM_NAMES`), so
        ``control.input_output_response(sys, ..., params={"mass": 0.55})``
        simulates another mass without rebuilding; the controller believes
        in the model's nominal parameters, as in :func:`~quadctl.simulate`.

        Parameters
        ----------
        gains : Gains, dict or array_like, optional
            Default gains (the controller's).
        params : QuadrotorParams, optional
            Default plant parameters (the scenario's, else the model's).
        disturbances : bool
            Add the disturbance inputs.
        name : str, optional
            System name (default ``"closed_loop"``).
        **kw
            Passed to :func:`control.nlsys`.

        Returns
        -------
        control.NonlinearIOSystem

        Examples
        --------
        >>> import numpy as np, control as ct, quadctl as qc
        >>> sc = qc.Scenario.tilt(15, t_final=1.0)
        >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID.preset("apso"), sc)
        >>> sys = cl.as_iosystem()
        >>> sys.ninputs == len(cl.reference_names), sys.nstates
        (True, 16)
        >>> t = np.linspace(0, 1, 101)
        >>> x0 = np.r_[sc.initial_state(), np.zeros(4)]
        >>> resp = ct.input_output_response(sys, t, cl.reference_inputs(t).T, x0,
        ...                                 solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10})
        >>> r = qc.simulate(cl.model, cl.controller, sc)     # RK4 at 1 ms, across rotor clipping
        >>> bool(abs(resp.outputs[0, -1] - r["phi"][-1]) < 1e-3)
        True
        """
        if not isinstance(disturbances, bool):
            raise TypeError(f"disturbances must be a bool, got {disturbances!r}")
        k, p, pc, _, _ = self._numbers(gains, params, None)
        gnames = self.controller.gains_type.names()
        clash = set(gnames) & set(PARAM_NAMES)
        if clash:  # pragma: no cover - a gains class would have to reuse a parameter name
            raise ValueError(f"gain names {sorted(clash)} are also plant parameter names")
        F = self.field
        nz, nr, nd = self.nx + self.nc, len(self.reference_names), len(DISTURBANCE_NAMES)
        z = ca.SX.sym("z", nz)
        u = ca.SX.sym("u", nr + (nd if disturbances else 0))
        ks, ps = ca.SX.sym("k", len(gnames)), ca.SX.sym("p", len(PARAM_NAMES))
        dv = u[nr:] if disturbances else ca.DM.zeros(nd)
        g = ca.Function("qc_closed_loop_io", [z, u, ks, ps],
                        [F(z, u[:nr], ks, ps, ca.DM(pc), dv), z])
        names = list(self.state_names)
        inputs = list(self.reference_names) + (list(DISTURBANCE_NAMES) if disturbances else [])
        return nlsys(g, states=names, inputs=inputs, outputs=names,
                     params=[(gnames, k), (PARAM_NAMES, p)], name=name or "closed_loop",
                     strict=True, **kw)


def closed_loop(model, controller, scenario=None, cost=None, backend="auto") -> ClosedLoop:
    """The :class:`ClosedLoop` of a model and a controller (for a scenario).

    The expensive parts are cached by structure: the key holds only what
    changes the expressions -- the model's
    :meth:`~quadctl.model.QuadrotorModel.structure_key`, the controller's
    :meth:`~quadctl.controllers.base.Controller.structure_key`, the
    scenario's :meth:`~quadctl.scenarios.Scenario.structure_key`, the
    cost's :meth:`~quadctl.costs.Cost.structure_key` (its kind, and whether
    it weighs ``x`` or ``y`` at all) and the backend.  Gains, plant parameters, setpoints,
    disturbance sizes, cost weights, the step ``dt`` and the horizon are
    numbers of the compiled loop, so any of them reuses it.

    Parameters
    ----------
    model : QuadrotorModel
        The plant (and the controller's design model).
    controller : Controller
        The control law.
    scenario : Scenario, optional
        Gives the structure of the references and disturbances, ``dt`` [s]
        and the horizon of the simulation rolls; without one, the loop
        offers its vector field, linearization and python-control system.
    cost : Cost or str, optional
        Running cost (default: the scenario's
        :attr:`~quadctl.scenarios.Scenario.default_cost`); only its
        :meth:`~quadctl.costs.Cost.structure_key` shapes the code.
    backend : {"auto", "c", "vm"}
        Compiled C (cached on disk), or CasADi's VM.

    Returns
    -------
    ClosedLoop

    Examples
    --------
    >>> import quadctl as qc
    >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0))
    >>> cl.N, cl.nx, cl.nc, cl.backend in ("c", "vm")
    (1000, 12, 4, True)
    >>> cl.step is qc.closed_loop(qc.QuadrotorModel(), qc.PID.preset("pso"),
    ...                           qc.Scenario.tilt(55, t_final=3.0)).step   # same structure
    True
    """
    if scenario is not None:
        controller.check_scenario(scenario)
    return ClosedLoop(model, controller, scenario, cost, backend)
