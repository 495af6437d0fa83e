"""Scenarios: initial state, references (with derivatives), disturbances,
plant parameters and horizon.

References and disturbances are small parametric families whose *numbers*
enter the compiled closed loop as inputs, so changing a setpoint, a
disturbance's size or time, or the horizon's initial state needs no
recompilation; only their *kinds* are structural.  Reference derivatives (up
to fourth order, needed by sliding-mode and backstepping laws and by the
position loop) come from automatic differentiation of the reference
expression.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import _validate as _v
from . import channels as _channels
from .costs import Cost, get_cost
from .model import DISTURBANCE_NAMES, STATE_NAMES
from .params import QuadrotorParams

_REF_STATES: tuple[str, ...] = tuple(c.state for c in _channels.CHANNELS)
"""The states a reference is kept for, in the order of the laws' reference matrix."""

__all__ = [
    "Reference", "Constant", "Step", "SmoothStep", "Sine",
    "Disturbance", "Scenario",
]


def _num(name, v, **kw):
    """A finite real number (numpy scalars accepted); ``**kw`` as :func:`quadctl._validate.real`."""
    return _v.real(v, name, **kw)


_TILT_LIMIT = math.pi / 2
"""|phi| and |theta| must stay below this (rad): the Euler-angle model is singular there."""
_TILTED = (_channels.channel("roll").state, _channels.channel("pitch").state)
"""The tilt states (roll and pitch) bounded by :data:`_TILT_LIMIT`."""
_MOVING = (_channels.channel("x").state, _channels.channel("y").state)
"""The horizontal positions: a scenario whose references move them tracks a path."""


class Reference:
    """Base class of reference signals ``r(t)``; subclasses are frozen dataclasses.

    A reference is a *parametric family*: :meth:`expression` builds ``r`` as
    a CasADi expression of time ``t`` and a parameter vector ``q``, and
    :meth:`values` gives this instance's numbers for ``q``.  The compiled
    closed loop takes ``q`` as an input, so references of the same class
    share a compiled loop, and the derivatives up to ``r''''`` that the
    control laws need come from automatic differentiation in ``t``.  A
    reference is in the units of its channel: rad for ``phi, theta, psi``,
    m for ``z, x, y``.

    To write one, subclass as a frozen dataclass and implement
    :meth:`values` and :meth:`expression`.  The class (its module and
    qualified name) is part of :meth:`Scenario.structure_key`.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Ramp(Reference):
    ...     slope: float = 1.0          # channel units per second
    ...     def values(self):
    ...         return (self.slope,)
    ...     def expression(self, t, q):
    ...         return q[0] * t
    >>> r = Ramp(0.5)
    >>> r(4.0), r(4.0, order=1), r.n_params
    (2.0, 0.5, 1)
    >>> r([0.0, 1.0, 2.0]).tolist()
    [0.0, 0.5, 1.0]
    """

    def values(self) -> tuple[float, ...]:
        """The numeric parameters, in the order :meth:`expression` reads them.

        Returns
        -------
        tuple of float
            The numbers handed to the compiled loop as ``q``.
        """
        raise NotImplementedError

    def expression(self, t, q):
        """CasADi expression of ``r`` in time ``t`` and parameter symbols ``q``.

        Parameters
        ----------
        t : casadi.SX
            Time [s], a scalar symbol.
        q : casadi.SX
            Parameter symbols, shape ``(n_params,)``, laid out as
            :meth:`values`.

        Returns
        -------
        casadi.SX
            Scalar ``r(t)`` in the channel's unit (rad or m); it must keep
            ``t`` as a symbol (write ``q[0] + 0 * t`` for a constant) so
            that its derivatives can be taken.
        """
        raise NotImplementedError

    @property
    def n_params(self) -> int:
        """Number of numeric parameters, ``len(values())``."""
        return len(self.values())

    def __call__(self, t, order: int = 0) -> np.ndarray:
        """Evaluate the reference (or its ``order``-th derivative) at times ``t``.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s].
        order : int
            Derivative order (0 for the value), taken by automatic
            differentiation of :meth:`expression`.

        Returns
        -------
        float or numpy.ndarray
            A float for a scalar ``t``, else an array of ``t``'s size; in
            the channel's unit per ``s**order``.
        """
        order = _v.count(order, "order")
        try:
            tt = np.atleast_1d(np.asarray(t, dtype=float))
        except (TypeError, ValueError):
            raise TypeError(f"t must be a time or an array of times, got {t!r}") from None
        if not np.all(np.isfinite(tt)):
            raise ValueError(f"t must be finite, got {t!r}")
        ts = ca.SX.sym("t")
        q = ca.SX.sym("q", self.n_params)
        e = self.expression(ts, q)
        for _ in range(order):
            e = ca.jacobian(e, ts)
        f = ca.Function("r", [ts, q], [e])
        out = np.array(f.map(tt.size)(tt.reshape(1, -1), np.array(self.values()))).ravel()
        return out if np.ndim(t) else float(out[0])


@dataclass(frozen=True)
class Constant(Reference):
    """A constant setpoint.

    Parameters
    ----------
    value : float
        The setpoint, in the channel's unit (rad or m).  Default 0.

    Examples
    --------
    >>> Constant(4.0)(1.0)
    4.0
    """

    value: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "value", _num("Constant.value", self.value))

    def values(self):
        return (self.value,)

    def expression(self, t, q):
        """``r(t) = q[0]``, the setpoint (``0 * t`` keeps ``t`` in the expression).

        Parameters
        ----------
        t : casadi.SX
            Time [s].
        q : casadi.SX
            ``(value,)``, as :meth:`values`.

        Returns
        -------
        casadi.SX
        """
        return q[0] + 0 * t


@dataclass(frozen=True)
class Step(Reference):
    """A hard step from ``initial`` to ``final`` at ``time`` (derivatives zero).

    The step's impulse is not seen by the laws: its derivatives are zero
    everywhere (use :class:`SmoothStep` for laws that need ``r'``).

    Parameters
    ----------
    initial, final : float
        Values before and from ``time`` on, in the channel's unit (rad or
        m).  Defaults 0 and 1.
    time : float
        Step time [s].  Default 0.

    Examples
    --------
    >>> Step(0.0, 1.0, 2.0)([1.0, 3.0]).tolist()
    [0.0, 1.0]
    """

    initial: float = 0.0
    final: float = 1.0
    time: float = 0.0

    def __post_init__(self):
        for n in ("initial", "final", "time"):
            object.__setattr__(self, n, _num(f"Step.{n}", getattr(self, n)))

    def values(self):
        return (self.initial, self.final, self.time)

    def expression(self, t, q):
        """``r(t) = q[0]`` before ``t = q[2]``, ``q[1]`` from then on.

        Parameters
        ----------
        t : casadi.SX
            Time [s].
        q : casadi.SX
            ``(initial, final, time)``, as :meth:`values`.

        Returns
        -------
        casadi.SX
            Its derivatives in ``t`` are zero.
        """
        # the if_else has zero derivative in t: a step's derivative is ignored
        return q[0] + (q[1] - q[0]) * ca.if_else(t >= q[2], 1.0, 0.0)


@dataclass(frozen=True)
class SmoothStep(Reference):
    """A step smoothed by a 7th-order polynomial over ``duration`` seconds.

    Value and its first three derivatives are continuous, so laws that need
    ``r'''`` (backstepping) see no impulses.

    Parameters
    ----------
    initial, final : float
        Values before and after the transition, in the channel's unit (rad
        or m).  Defaults 0 and 1.
    time : float
        Start of the transition [s].  Default 0.
    duration : float
        Length of the transition [s], > 0; the midpoint is reached at
        ``time + duration / 2``.  Default 1.

    Examples
    --------
    >>> r = SmoothStep(3.0, 4.0, 0.0, 2.0)
    >>> r(1.0), r(5.0)
    (3.5, 4.0)
    """

    initial: float = 0.0
    final: float = 1.0
    time: float = 0.0
    duration: float = 1.0

    def __post_init__(self):
        for n in ("initial", "final", "time", "duration"):
            object.__setattr__(self, n, _num(f"SmoothStep.{n}", getattr(self, n)))
        if not self.duration > 0:
            raise ValueError(f"SmoothStep.duration must be positive, got {self.duration!r}")

    def values(self):
        return (self.initial, self.final, self.time, self.duration)

    def expression(self, t, q):
        """``r = q[0] + (q[1] - q[0]) s^4 (35 - 84 s + 70 s^2 - 20 s^3)``,
        ``s = clip((t - q[2]) / q[3], 0, 1)``.

        Parameters
        ----------
        t : casadi.SX
            Time [s].
        q : casadi.SX
            ``(initial, final, time, duration)``, as :meth:`values`.

        Returns
        -------
        casadi.SX
        """
        s = ca.fmin(ca.fmax((t - q[2]) / q[3], 0), 1)
        shape = s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3)
        return q[0] + (q[1] - q[0]) * shape


@dataclass(frozen=True)
class Sine(Reference):
    """``offset + amplitude sin(2 pi frequency t + phase)``.

    Parameters
    ----------
    amplitude : float
        In the channel's unit (rad or m).  Default 1.
    frequency : float
        [Hz] (cycles per second, not rad/s).  Default 1.
    phase : float
        [rad].  Default 0.
    offset : float
        Mean value, in the channel's unit.  Default 0.

    Examples
    --------
    >>> round(Sine(1.0, 0.25)(1.0), 12)
    1.0
    """

    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self):
        for n in ("amplitude", "frequency", "phase", "offset"):
            object.__setattr__(self, n, _num(f"Sine.{n}", getattr(self, n)))  # finite

    def values(self):
        return (self.amplitude, self.frequency, self.phase, self.offset)

    def expression(self, t, q):
        """``r(t) = q[3] + q[0] sin(2 pi q[1] t + q[2])``.

        Parameters
        ----------
        t : casadi.SX
            Time [s].
        q : casadi.SX
            ``(amplitude, frequency, phase, offset)``, as :meth:`values`.

        Returns
        -------
        casadi.SX
        """
        return q[3] + q[0] * ca.sin(2 * math.pi * q[1] * t + q[2])


def _disturbance_aliases() -> dict[str, str]:
    """Channel name/alias -> the disturbance input acting on it: a position
    channel's force along its axis (``z`` -> ``fz``), an angle's body torque
    about its axis (roll, pitch, yaw -> ``tx``, ``ty``, ``tz``)."""
    axes = "xyz"  # body / inertial axes, in the order of the angles' table rows
    out = {}
    for c in _channels.CHANNELS:
        if c.is_angle:
            target = "t" + axes[_channels.ANGLE_CHANNELS.index(c.name)]
        else:
            target = "f" + c.state
        if target in DISTURBANCE_NAMES:
            out.update(dict.fromkeys(c.names, target))
    return out


_DIST_ALIASES = _disturbance_aliases()


@dataclass(frozen=True)
class Disturbance:
    """A rectangular disturbance pulse on one force or torque axis.

    Parameters
    ----------
    channel : str
        ``"fx", "fy", "fz"`` (inertial force [N]) or ``"tx", "ty", "tz"``
        (body torque [N m]); aliases ``"z"`` -> ``"fz"``, ``"roll"`` ->
        ``"tx"``, ``"pitch"`` -> ``"ty"``, ``"yaw"`` -> ``"tz"``.
    magnitude : float
        Force [N] or torque [N m].
    start : float
        Onset time [s].
    duration : float
        Length [s]; ``inf`` for a persistent step.

    Examples
    --------
    >>> d = Disturbance("z", -2.0, start=5.0, duration=0.5)
    >>> d.channel, d.values()
    ('fz', (-2.0, 5.0, 0.5))
    """

    channel: str
    magnitude: float
    start: float = 0.0
    duration: float = math.inf

    def __post_init__(self):
        ch = _DIST_ALIASES.get(self.channel, self.channel) if isinstance(self.channel, str) else None
        if ch not in DISTURBANCE_NAMES:
            raise ValueError(f"Disturbance.channel must be one of {DISTURBANCE_NAMES} "
                             f"(or an alias {sorted(_DIST_ALIASES)}), got {self.channel!r}")
        object.__setattr__(self, "channel", ch)
        for n in ("magnitude", "start"):
            object.__setattr__(self, n, _num(f"Disturbance.{n}", getattr(self, n)))
        object.__setattr__(self, "duration",
                           _v.positive(self.duration, "Disturbance.duration", allow_inf=True))

    def values(self):
        """The numeric parameters, in the order :meth:`expression` reads them.

        Returns
        -------
        tuple of float
            ``(magnitude, start, duration)`` [N or N m, s, s].
        """
        return (self.magnitude, self.start, self.duration)

    def expression(self, t, q):
        """CasADi expression of the pulse: ``q[0]`` for ``q[1] <= t < q[1] + q[2]``, else 0.

        Parameters
        ----------
        t : casadi.SX
            Time [s].
        q : casadi.SX
            ``(magnitude, start, duration)``, as :meth:`values`.

        Returns
        -------
        casadi.SX
            The force [N] or torque [N m] on :attr:`channel` at ``t``.

        Examples
        --------
        >>> import casadi as ca
        >>> d = Disturbance("z", -2.0, start=5.0, duration=0.5)
        >>> t, q = ca.SX.sym("t"), ca.SX.sym("q", 3)
        >>> f = ca.Function("f", [t, q], [d.expression(t, q)])
        >>> [float(f(tk, d.values())) for tk in (4.9, 5.0, 5.4, 5.5)]
        [0.0, -2.0, -2.0, 0.0]
        """
        on = ca.logic_and(t >= q[1], t < q[1] + q[2])
        return q[0] * ca.if_else(on, 1.0, 0.0)


def _deg(v):
    return math.radians(v)


@dataclass(frozen=True)
class Scenario:
    """One simulation experiment.

    Parameters
    ----------
    x0 : dict or array_like
        Initial rigid-body state: a dict of state names (``"phi"``,
        ``"z"``, ...; angles in rad) with the rest zero, or a full array of
        the 12 states of eq 3.25.  At the voltage level the rotor speeds start
        at the plant's hover speed.  Every entry must be finite and
        ``|phi|``, ``|theta|`` below 90 deg (the Euler-angle model is singular
        there); anything else is a ``ValueError`` at construction.
    references : dict, optional
        Channel (``"phi", "theta", "psi", "z", "x", "y"`` or the aliases
        ``"roll"``...) -> :class:`Reference` or a float (a constant).  A
        channel without a reference holds its initial value.
    disturbances : sequence of Disturbance, optional
        Force and torque pulses added to the plant (stored as a tuple);
        pulses on the same channel add up.
    params : QuadrotorParams, optional
        The *plant's* parameters, the airframe that flies (for uncertainty
        studies); ``None``: the model's.  They do not change what the
        controller believes: that is the model's parameters, or the
        ``design`` argument of :func:`~quadctl.simulate` (a controller that
        knows the change: ``design=`` the same parameters).  The repr shows
        the fields that differ from Table 3.1.
    t_final : float
        Horizon [s], a whole number of steps ``dt``.  Default 10.
    dt : float
        Integration step (fixed-step RK4) [s].  Default 1e-3.
    bounds : dict, optional
        State name -> bound on its absolute value, in the state's unit
        (rad, rad/s, m, m/s); leaving it ends the run as diverged.
        ``|phi|`` and ``|theta|`` are bounded by 90 degrees unless given
        (a tilt past 90 degrees is upside down); on an Euler-angle model,
        which is singular there, a bound on them can only be smaller.
    sample_and_hold : bool
        ``False`` (default): the control law is part of the continuous
        closed loop (evaluated at every RK4 stage).  ``True``: the law is
        evaluated at each integration step and its command held over the
        step (zero-order hold), which shows the chattering of a
        discontinuous law such as sign-switching SMC; its own states still
        integrate continuously.  For a law at a rate of its own, with
        delays and discrete states, use ``control``.
    control : DigitalLoop, optional
        The digital loop (:mod:`quadctl.digital`): the control rate (a whole
        number of steps ``dt`` per period), the zero-order hold, the
        computation and measurement delays; the law's states advance once
        per period.  ``None`` (default): the law is continuous.  Not with
        ``sample_and_hold``.
    name : str
        Label in results and tables.
    wind : WindField, optional
        The inertial wind velocity over time (:mod:`quadctl.world`: constant,
        1-cosine gusts, Dryden turbulence, or their sum), the exogenous inputs
        ``wx, wy, wz``; it acts through the model's aerodynamic terms
        (``QuadrotorModel(aerodynamics=True)``).  Its numbers (a turbulence
        realisation's seed included) are numbers of the compiled loop.
    cost : Cost or str, optional
        The cost a run of this scenario integrates when its caller names
        none (:attr:`default_cost`; a name as :func:`~quadctl.costs.get_cost`,
        stored as the :class:`~quadctl.costs.Cost`).  ``None`` (default):
        the tracking cost (:meth:`~quadctl.costs.Cost.tracking`) if the
        ``x`` or ``y`` reference moves, else eq 5.1
        (:meth:`~quadctl.costs.Cost.thesis`).  An explicit ``cost=`` of
        :func:`~quadctl.simulate` and the other run functions wins over it.

    Examples
    --------
    >>> s = Scenario.tilt(15)
    >>> round(float(s.initial_state()[0]), 4), s.reference_values()["z"]
    (0.2618, (4.0,))
    >>> step = Scenario(x0={"z": 3.0}, references={"z": SmoothStep(3.0, 4.0, 1.0, 2.0)},
    ...                 disturbances=[Disturbance("fz", -1.0, start=5.0)], t_final=8.0)
    >>> step.n_steps, step.references["phi"]
    (8000, Constant(value=0.0))
    >>> step.default_cost.name, Scenario(references={"x": 1.0}).default_cost.name
    ('eq 5.1 (integrated)', 'tracking ISE (x, y, z)')
    """

    x0: object = None
    references: dict = field(default_factory=dict)
    disturbances: tuple = ()
    params: QuadrotorParams | None = None
    t_final: float = 10.0
    dt: float = 1e-3
    bounds: dict = field(default_factory=dict)
    sample_and_hold: bool = False
    name: str = "scenario"
    wind: object = None
    control: object = None
    cost: object = None

    def __post_init__(self):
        x0 = np.zeros(12)
        if isinstance(self.x0, dict):
            for k, v in _v.mapping_keys(self.x0, "Scenario.x0", STATE_NAMES).items():
                x0[STATE_NAMES.index(k)] = _num(f"Scenario.x0[{k!r}]", v)
        elif self.x0 is not None:
            try:
                a = np.asarray(self.x0, dtype=float).ravel()
            except (TypeError, ValueError):
                raise TypeError(f"Scenario.x0 must be a dict of states or an array of 12 (or 16) "
                                f"real numbers, got {self.x0!r}") from None
            if a.size not in (12, 16):
                raise ValueError(f"Scenario.x0 must have 12 (or 16) entries, got {a.size}")
            x0 = a
        bad = np.flatnonzero(~np.isfinite(x0))
        if bad.size:
            i = int(bad[0])
            name = STATE_NAMES[i] if i < len(STATE_NAMES) else f"x0[{i}]"
            raise ValueError(f"Scenario.x0 must be finite; {name} is {x0[i]!r}")
        for k in _TILTED:
            v = x0[STATE_NAMES.index(k)]
            if not abs(v) < _TILT_LIMIT:
                raise ValueError(f"Scenario.x0[{k!r}] = {v!r} rad ({math.degrees(v):.6g} deg): "
                                 f"|{k}| must be below 90 deg, where the Euler-angle model is "
                                 "singular")
        object.__setattr__(self, "x0", tuple(x0.tolist()))
        refs = {}
        given = _v.mapping_keys(dict(self.references), "Scenario.references",
                                _channels.aliases(), resolve=_channels.state_name)
        for (c, r), ch in zip(given.items(), dict(self.references)):
            if isinstance(r, numbers.Real) and not isinstance(r, (bool, np.bool_)):
                r = Constant(_num(f"Scenario.references[{ch!r}]", r))
            if not isinstance(r, Reference):
                raise TypeError(f"Scenario.references[{ch!r}] must be a Reference or a float, "
                                f"got {type(r).__name__}")
            for j, q in enumerate(r.values()):  # user subclasses too
                _num(f"Scenario.references[{ch!r}].values()[{j}]", q)
            refs[c] = r
        for c in _REF_STATES:
            refs.setdefault(c, Constant(x0[STATE_NAMES.index(c)]))
        object.__setattr__(self, "references", {c: refs[c] for c in _REF_STATES})
        dist = self.disturbances
        dist = (dist,) if isinstance(dist, Disturbance) else tuple(dist)   # one is a sequence of one
        for d in dist:
            if not isinstance(d, Disturbance):
                raise TypeError(f"Scenario.disturbances must hold Disturbance objects, got {d!r}")
        object.__setattr__(self, "disturbances", dist)
        if self.params is not None and not isinstance(self.params, QuadrotorParams):
            raise TypeError(f"Scenario.params must be a QuadrotorParams or None, got "
                            f"{type(self.params).__name__}")
        tf = _v.positive(self.t_final, "Scenario.t_final")
        dt = _v.positive(self.dt, "Scenario.dt")
        if not tf >= dt:
            raise ValueError(f"Scenario.t_final ({tf!r}) must be at least dt ({dt!r})")
        n = tf / dt
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise ValueError(f"Scenario.t_final ({tf}) must be a whole number of steps dt ({dt})")
        object.__setattr__(self, "t_final", tf)
        object.__setattr__(self, "dt", dt)
        b = {}
        for k, v in _v.mapping_keys(dict(self.bounds), "Scenario.bounds", STATE_NAMES).items():
            b[k] = _v.positive(v, f"Scenario.bounds[{k!r}]", allow_inf=True)
        object.__setattr__(self, "bounds", b)
        if not isinstance(self.sample_and_hold, (bool, np.bool_)):
            raise TypeError(f"Scenario.sample_and_hold must be a bool, got {self.sample_and_hold!r}")
        object.__setattr__(self, "sample_and_hold", bool(self.sample_and_hold))
        if not isinstance(self.name, str):
            raise TypeError(f"Scenario.name must be a str, got {self.name!r}")
        if self.control is not None:
            from .digital import DigitalLoop

            if not isinstance(self.control, DigitalLoop):
                raise TypeError(f"Scenario.control must be a DigitalLoop or None, got "
                                f"{type(self.control).__name__}")
            if self.sample_and_hold:
                raise ValueError("Scenario: sample_and_hold=True and control="
                                 f"{self.control!r} are two digital loops; give one (control "
                                 f"holds the command at its rate)")
            self.control.check(dt)
        if self.wind is not None:
            from .world import WindField

            if not isinstance(self.wind, WindField):
                raise TypeError(f"Scenario.wind must be a wind field of quadctl.world "
                                f"(ConstantWind, GustWind, DrydenWind, SumWind) or None, got "
                                f"{type(self.wind).__name__}")
        if self.cost is not None:
            if not isinstance(self.cost, (str, Cost)):
                raise TypeError(f"Scenario.cost must be a Cost, a cost's name or None, got "
                                f"{type(self.cost).__name__}")
            try:
                object.__setattr__(self, "cost", get_cost(self.cost))
            except ValueError as exc:
                raise ValueError(f"Scenario.cost: {exc}") from None

    # -- constructors ---------------------------------------------------------
    @classmethod
    def tilt(cls, angle_deg: float = 15.0, *, z0: float = 3.0, z_ref: float = 4.0,
             disturbances=(), params=None, t_final: float = 10.0, dt: float = 1e-3,
             name: str | None = None) -> "Scenario":
        """The thesis's scenario: roll, pitch, yaw start at ``angle_deg`` and
        return to 0, altitude climbs from ``z0`` to ``z_ref``.

        Parameters
        ----------
        angle_deg : float or sequence of 3 floats
            Initial roll, pitch and yaw [deg] (15 and 55 in chapter 5), or
            the three separately, ``(roll, pitch, yaw)`` (roll and pitch
            strictly within +-90, yaw within +-180).
        z0, z_ref : float
            Initial and desired altitude [m].
        disturbances, params, t_final, dt, name
            As :class:`Scenario` (``name`` defaults to
            ``"tilt <angle_deg> deg"``).

        Returns
        -------
        Scenario

        Examples
        --------
        >>> s = Scenario.tilt(55, t_final=1.0)
        >>> s.name, s.n_steps, round(float(s.initial_state()[2]), 4)
        ('tilt 55 deg', 1000, 0.9599)
        >>> Scenario.tilt((10, 0, 0)).name                # roll only
        'tilt roll 10, pitch 0, yaw 0 deg'
        """
        per_axis = isinstance(angle_deg, (tuple, list, np.ndarray))
        if per_axis:
            if len(angle_deg) != 3:
                raise ValueError(f"Scenario.tilt: angle_deg must be a number or three "
                                 f"(roll, pitch, yaw) [deg], got {len(angle_deg)} values")
            angles = tuple(_num(f"Scenario.tilt: angle_deg[{i}] ({n})", v)
                           for i, (n, v) in enumerate(zip(_channels.ANGLE_CHANNELS, angle_deg)))
        else:
            angles = (_num("Scenario.tilt: angle_deg", angle_deg),) * 3
        z0 = _num("Scenario.tilt: z0", z0)
        z_ref = _num("Scenario.tilt: z_ref", z_ref)
        if name is not None and not isinstance(name, str):
            raise TypeError(f"Scenario.tilt: name must be a str or None, got {name!r}")
        for n, v in zip(_channels.ANGLE_CHANNELS, angles):
            if not abs(v) < (90.0 if n != "yaw" or not per_axis else 180.0):
                what = "angle_deg" if not per_axis else f"angle_deg ({n})"
                lim = 180 if per_axis and n == "yaw" else 90
                why = ("" if lim == 180 else
                       " (the Euler-angle model is singular at 90 deg)")
                raise ValueError(f"Scenario.tilt: {what} must be strictly between -{lim} and "
                                 f"{lim}{why}, got {v!r}")
        r, p, y = (_deg(v) for v in angles)
        label = (f"tilt {angles[0]:g} deg" if not per_axis else
                 f"tilt roll {angles[0]:g}, pitch {angles[1]:g}, yaw {angles[2]:g} deg")
        return cls(x0={"phi": r, "theta": p, "psi": y, "z": z0},
                   references={"phi": 0.0, "theta": 0.0, "psi": 0.0, "z": z_ref},
                   disturbances=disturbances, params=params, t_final=t_final, dt=dt,
                   name=name or label)

    def replace(self, **changes) -> "Scenario":
        """Copy with some fields changed.

        Parameters
        ----------
        **changes
            Field name (``t_final``, ``dt``, ``references``...) -> new
            value, validated as by the constructor.

        Returns
        -------
        Scenario

        Examples
        --------
        >>> Scenario.tilt(15).replace(t_final=2.0, dt=0.01).n_steps
        200
        """
        import dataclasses

        return dataclasses.replace(self, **changes)

    @property
    def moves(self) -> bool:
        """Whether the scenario asks the vehicle to fly somewhere: its ``x`` or ``y``
        reference is not the constant initial position (a trajectory, a
        waypoint, a position step)."""
        for c in _MOVING:
            r, start = self.references[c], self.x0[STATE_NAMES.index(c)]
            if not (isinstance(r, Constant) and r.value == start):
                return True
        return False

    @property
    def default_cost(self) -> Cost:
        """The cost a run integrates when its caller names none.

        The scenario's ``cost`` if it has one; else the tracking cost
        (:meth:`~quadctl.costs.Cost.tracking`, ISE of ``x, y, z``) if the
        scenario :attr:`moves`, since eq 5.1 scores roll and pitch against
        references the vehicle must leave to follow a path; else eq 5.1
        integrated (:meth:`~quadctl.costs.Cost.thesis`).

        Returns
        -------
        Cost

        Examples
        --------
        >>> Scenario.tilt(15).default_cost.name
        'eq 5.1 (integrated)'
        >>> Scenario.tilt(15).replace(cost="itae").default_cost.name
        'ITAE'
        """
        if self.cost is not None:
            return self.cost
        return Cost.tracking() if self.moves else Cost.thesis()

    # -- numbers handed to the compiled loop ---------------------------------
    @property
    def n_steps(self) -> int:
        """Number of RK4 steps of the horizon, ``t_final / dt``."""
        return int(round(self.t_final / self.dt))

    def initial_state(self) -> np.ndarray:
        """The initial state as an array.

        Returns
        -------
        numpy.ndarray
            Shape ``(12,)`` in the order of eq 3.25 (or ``(16,)`` if
            ``x0`` was given with rotor speeds); the simulator appends the
            plant's hover rotor speeds at the voltage level.
        """
        return np.array(self.x0)

    def structure_key(self) -> tuple:
        """What changes the compiled closed loop's structure (not its numbers).

        Returns
        -------
        tuple
            The reference class per channel (in the order of
            :data:`quadctl.channels.CHANNELS`), the disturbances' channels,
            the bounded states and ``sample_and_hold``: it is part of
            :func:`quadctl.closed_loop`'s cache key; setpoints, disturbance
            sizes and times, bound values, ``x0``, ``dt`` and the horizon are
            not (they are numbers of the compiled loop).

        Examples
        --------
        >>> Scenario.tilt(15).structure_key() == Scenario.tilt(55, z_ref=6).structure_key()
        True
        """
        return (tuple(f"{type(r).__module__}.{type(r).__qualname__}"
                      for r in (self.references[c] for c in _REF_STATES)),
                tuple(d.channel for d in self.disturbances), tuple(sorted(self.bounds)),
                self.sample_and_hold,
                None if self.wind is None else self.wind.structure_key(),
                None if self.control is None else self.control.structure_key())

    def reference_values(self) -> dict:
        """The references' numeric parameters, per channel.

        Returns
        -------
        dict
            Channel (``"phi", "theta", "psi", "z", "x", "y"``) -> tuple of
            :meth:`Reference.values` (rad or m, s, Hz as the reference
            class documents).
        """
        return {c: self.references[c].values() for c in _REF_STATES}

    def __repr__(self):
        refs = ", ".join(f"{c}={r}" for c, r in self.references.items()
                         if not (isinstance(r, Constant) and r.value == self.x0[STATE_NAMES.index(c)]))
        plant = ""
        if self.params is not None:
            import dataclasses

            nominal = QuadrotorParams()
            diff = [f"{f.name}={getattr(self.params, f.name):g} {f.metadata.get('unit', '')}"
                    .strip() for f in dataclasses.fields(QuadrotorParams)
                    if getattr(self.params, f.name) != getattr(nominal, f.name)]
            plant = f", plant: {', '.join(diff) or 'Table 3.1'}"
        wind = "" if self.wind is None else f", wind={type(self.wind).__name__}"
        ctl = "" if self.control is None else f", control={self.control!r}"
        cost = "" if self.cost is None else f", cost={self.cost.name!r}"
        return (f"Scenario({self.name!r}, t_final={self.t_final:g}, dt={self.dt:g}, "
                f"refs: {refs or 'hold'}, disturbances={len(self.disturbances)}{wind}{ctl}"
                f"{cost}{plant})")
