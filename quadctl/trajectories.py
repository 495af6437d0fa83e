"""Trajectories to fly: hover, steps, waypoints, circle, figure-eight, helix.

A :class:`Trajectory` is a set of :class:`~quadctl.scenarios.Reference`
objects for the position channels ``x, y, z`` and the yaw ``psi``, so it
plugs into a :class:`~quadctl.Scenario` (:meth:`Trajectory.scenario`) and
the position loop (:class:`~quadctl.controllers.position.PositionController`)
sees its value and *exact* time derivatives, taken by automatic
differentiation of closed-form expressions (no splines fitted, no finite
differences).  The loop's second derivative of the desired attitude needs
the fourth derivative (snap) of the position, so the shapes are chosen to
have it:

* :class:`MinimumSnap` and :class:`MinimumJerk`: waypoints joined by
  rest-to-rest segments, each the minimum-snap (7th-order, velocity,
  acceleration and jerk zero at both ends) or minimum-jerk (5th-order,
  velocity and acceleration zero at both ends) polynomial between two
  waypoints.  Up to :data:`MAX_SEGMENTS` segments per trajectory, laid out
  in a fixed-size parameter vector so that every waypoint mission shares
  one compiled closed loop.
* :class:`Periodic`: ``offset + rate tau + amplitude sin(2 pi f tau +
  phase)`` in a warped time ``tau(t)`` that starts at rest: ``tau' =
  s^4 (35 - 84 s + 70 s^2 - 20 s^3)``, ``s = t / warmup`` clipped to [0, 1],
  so the vehicle leaves hover with velocity, acceleration, jerk and snap
  all continuous, and ``tau = t - warmup / 2`` once warmed up.  Circles,
  figure-eights and helices are made of it.

:meth:`Trajectory.feasibility` checks a trajectory against an airframe
before it is flown: the force ``F = m (p'' + g e3) + Kt p'`` it needs, the
rotor speed ``sqrt(|F| / (4 Kf))`` of four equally loaded rotors against
``omega_max``, the tilt ``atan(|F_h| / F_z)`` against the position loop's
tilt limit, and the torques: the moments that turn the airframe along the
attitude the trajectory needs (from its jerk and snap and the yaw's
derivatives), which the rotors must give together with the thrust, each
rotor's ``Omega^2`` (eq 3.27) within ``[omega_min^2, omega_max^2]``.
:meth:`Trajectory.check` (called by :meth:`Trajectory.scenario`) refuses
an infeasible one, naming the segment and by how much it exceeds the
limit.

Examples
--------
>>> tr = figure_eight(width=2.0, height=1.0, period=8.0)
>>> tr.name, tr.duration
('figure-eight', 10.0)
>>> p = tr(2.0)                        # at the end of the warm-up: (x, y, z) [m]
>>> bool(abs(p[0]) < 1.0 and abs(p[2] - 1.0) < 1e-12)
True
>>> tr(0.0, order=1).tolist()          # from hover
[0.0, 0.0, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ._validate import is_int, is_real
from . import channels as _channels
from .costs import Cost
from .params import QuadrotorParams
from .scenarios import Constant, Reference, Scenario, _num

__all__ = [
    "MAX_SEGMENTS", "Periodic", "RestToRest", "MinimumSnap", "MinimumJerk",
    "Segment", "Trajectory", "Feasibility", "SegmentCheck", "InfeasibleTrajectory",
    "hover", "steps", "waypoints", "circle", "figure_eight", "helix",
]

MAX_SEGMENTS = 16
"""Most rest-to-rest segments one :class:`RestToRest` reference holds."""

_X, _Y, _Z = (_channels.channel(n) for n in "xyz")
_YAW = _channels.channel("yaw")


def _warp(t, tw):
    """Warped time ``tau(t)``: 0 before 0, ``tau'`` a 7th-order smooth step up to ``tw``."""
    tws = ca.fmax(tw, 1e-9)
    s = ca.fmin(ca.fmax(t / tws, 0), 1)
    integral = s**5 * (7 - 14 * s + 10 * s**2 - 2.5 * s**3)   # int_0^s of the smooth step
    return ca.if_else(tw > 0, tws * integral + ca.fmax(t - tws, 0), t)


@dataclass(frozen=True)
class Periodic(Reference):
    """``offset + rate tau + amplitude sin(2 pi frequency tau + phase)``, warped time ``tau``.

    ``tau(t)`` is 0 before ``start`` and leaves it at rest (with a warm-up): over
    ``warmup`` seconds its rate rises from 0 to 1 along the 7th-order
    smooth step, so every derivative up to the fourth is continuous;
    afterwards ``tau = t - start - warmup / 2``.

    Parameters
    ----------
    amplitude : float
        In the channel's unit (m, or rad for yaw).  Default 1.
    frequency : float
        [Hz].  Default 1.
    phase : float
        [rad].  Default 0.
    offset : float
        Value at ``tau = 0`` minus ``amplitude sin(phase)``.  Default 0.
    rate : float
        Drift per unit of ``tau`` (e.g. a helix's climb [m/s]).  Default 0.
    warmup : float
        [s], >= 0.  Default 0 (no warm-up: the motion starts at full speed).
    start : float
        [s].  Default 0.

    Examples
    --------
    >>> r = Periodic(amplitude=1.0, frequency=0.25, warmup=2.0)
    >>> r(0.0, order=1), round(r(3.0), 12) == round(math.sin(math.pi / 2 * 2.0), 12)
    (0.0, True)
    """

    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0
    rate: float = 0.0
    warmup: float = 0.0
    start: float = 0.0

    def __post_init__(self):
        for n in ("amplitude", "frequency", "phase", "offset", "rate", "warmup", "start"):
            object.__setattr__(self, n, _num(f"Periodic.{n}", getattr(self, n)))
        if self.warmup < 0:
            raise ValueError(f"Periodic.warmup must be >= 0, got {self.warmup!r}")

    def values(self):
        return (self.amplitude, self.frequency, self.phase, self.offset, self.rate,
                self.warmup, self.start)

    def expression(self, t, q):
        """The reference in time ``t`` and parameters ``q`` (as :meth:`values`).

        Parameters
        ----------
        t : casadi.SX
        q : casadi.SX

        Returns
        -------
        casadi.SX
        """
        tau = _warp(t - q[6], q[5])
        return q[3] + q[4] * tau + q[0] * ca.sin(2 * math.pi * q[1] * tau + q[2])


@dataclass(frozen=True)
class RestToRest(Reference):
    """Waypoints joined by rest-to-rest polynomial segments (base class).

    ``r(t) = initial + sum_i delta_i shape((t - t_i) / T_i)``, the shape
    rising from 0 to 1 with zero derivatives at both ends (of the orders
    its subclass names).  Before the first segment, between segments and
    after the last, the reference rests.

    Parameters
    ----------
    initial : float
        Value before the first segment (channel unit).
    segments : sequence of (start, duration, delta)
        Each segment's start [s], duration [s] (> 0) and change of value;
        at most :data:`MAX_SEGMENTS`, not overlapping.

    Examples
    --------
    >>> r = MinimumSnap(0.0, ((0.0, 2.0, 1.0), (3.0, 1.0, -2.0)))
    >>> r(1.0), r(2.5), r(5.0), r(1.0, order=1) > 0
    (0.5, 1.0, -1.0, True)
    """

    initial: float = 0.0
    segments: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "initial", _num(f"{type(self).__name__}.initial", self.initial))
        segs = []
        for i, s in enumerate(self.segments):
            try:
                t0, T, d = (float(v) for v in s)
            except (TypeError, ValueError):
                raise TypeError(f"{type(self).__name__}.segments[{i}] must be (start, "
                                f"duration, delta), got {s!r}") from None
            if not (math.isfinite(t0) and math.isfinite(T) and math.isfinite(d)) or T <= 0:
                raise ValueError(f"{type(self).__name__}.segments[{i}] needs finite values and "
                                 f"a positive duration, got {s!r}")
            if segs and t0 < segs[-1][0] + segs[-1][1] - 1e-12:
                raise ValueError(f"{type(self).__name__}.segments[{i}] starts at {t0:g} s, "
                                 f"before the previous one ends")
            segs.append((t0, T, d))
        if len(segs) > MAX_SEGMENTS:
            raise ValueError(f"{type(self).__name__} holds at most {MAX_SEGMENTS} segments, "
                             f"got {len(segs)}")
        object.__setattr__(self, "segments", tuple(segs))

    # the shape ``s^_LOW (c_0 + c_1 s + c_2 s^2 + ...)``, c = _COEFFS (subclasses)
    _LOW = 0
    _COEFFS = ()

    @classmethod
    def shape(cls, s):
        """The segment's shape, rising from 0 to 1 (the subclass's polynomial).

        Parameters
        ----------
        s : casadi.SX
            Normalized time in the segment, in [0, 1].

        Returns
        -------
        casadi.SX
        """
        if not cls._COEFFS:
            raise NotImplementedError
        c = cls._COEFFS
        poly = c[0]
        for i in range(1, len(c)):
            poly = poly + c[i] * (s if i == 1 else s**i)
        return s**cls._LOW * poly

    def values(self):
        pad = [(0.0, 1.0, 0.0)] * (MAX_SEGMENTS - len(self.segments))
        return (self.initial,) + tuple(v for s in self.segments + tuple(pad) for v in s)

    def expression(self, t, q):
        """``initial + sum_i delta_i shape(clip((t - t_i) / T_i, 0, 1))``.

        Parameters
        ----------
        t : casadi.SX
        q : casadi.SX
            ``(initial, t_0, T_0, delta_0, ...)``, :data:`MAX_SEGMENTS` segments.

        Returns
        -------
        casadi.SX
        """
        e = q[0] + 0 * t
        for i in range(MAX_SEGMENTS):
            t0, T, d = q[1 + 3 * i], q[2 + 3 * i], q[3 + 3 * i]
            s = ca.fmin(ca.fmax((t - t0) / T, 0), 1)
            e = e + d * self.shape(s)
        return e


@dataclass(frozen=True)
class MinimumSnap(RestToRest):
    """Rest-to-rest minimum-snap segments: ``35 s^4 - 84 s^5 + 70 s^6 - 20 s^7``.

    Velocity, acceleration and jerk are zero at both ends of each segment
    (the snap jumps there); the peak speed is ``35/16 |delta| / T``.

    Parameters
    ----------
    initial : float
        Value before the first segment (channel unit).
    segments : sequence of (start, duration, delta)
        As :class:`RestToRest`.

    Examples
    --------
    >>> MinimumSnap(0.0, ((0.0, 1.0, 1.0),))(0.5)
    0.5
    """

    _LOW, _COEFFS = 4, (35, -84, 70, -20)


@dataclass(frozen=True)
class MinimumJerk(RestToRest):
    """Rest-to-rest minimum-jerk segments: ``10 s^3 - 15 s^4 + 6 s^5``.

    Velocity and acceleration are zero at both ends (the jerk jumps there,
    so the position loop's desired attitude rate jumps); the peak speed is
    ``15/8 |delta| / T``.

    Parameters
    ----------
    initial : float
        Value before the first segment (channel unit).
    segments : sequence of (start, duration, delta)
        As :class:`RestToRest`.

    Examples
    --------
    >>> MinimumJerk(0.0, ((0.0, 1.0, 1.0),))(0.5)
    0.5
    """

    _LOW, _COEFFS = 3, (10, -15, 6)


_PEAK_SPEED = {MinimumSnap: 35.0 / 16.0, MinimumJerk: 15.0 / 8.0}


@dataclass(frozen=True)
class Segment:
    """A named time interval of a trajectory (what feasibility reports name).

    Attributes
    ----------
    name : str
        e.g. ``"segment 2 (waypoint 2 -> 3)"`` or ``"lap 1"``.
    start, end : float
        [s].
    """

    name: str
    start: float
    end: float


@dataclass(frozen=True)
class SegmentCheck:
    """The demands of one segment against the airframe's limits.

    Attributes
    ----------
    segment : Segment
    thrust : float
        Largest total thrust needed [N].
    thrust_time : float
        When it is needed [s].
    thrust_limit : float
        ``4 Kf omega_max^2`` [N] (``inf`` for ideal rotors).
    tilt : float
        Largest tilt needed [rad].
    tilt_time : float
        When it is needed [s].
    tilt_limit : float
        [rad].
    min_thrust : float
        Smallest vertical force needed [N] (negative: faster than free fall).
    torque : tuple of float
        Largest moments needed about the body x, y, z axes, ``(l U2, l U3,
        U4)`` in absolute value [N m]: what flying the trajectory's attitude
        (its angular acceleration, the gyroscopic and drag terms) takes.
    rotor_sq_max, rotor_sq_min : float
        Largest and smallest squared rotor speed any rotor needs to give
        the thrust *and* the moments at once, ``Omega^2 = M^-1 U`` (eq 3.27)
        [rad^2/s^2].
    rotor_max_time, rotor_min_time : float
        When they are needed [s].
    rotor_max, rotor_min : int
        Which rotor (1..4).
    rotor_limits : (float, float)
        ``(omega_min^2, omega_max^2)`` [rad^2/s^2].
    """

    segment: Segment
    thrust: float
    thrust_time: float
    thrust_limit: float
    tilt: float
    tilt_time: float
    tilt_limit: float
    min_thrust: float
    torque: tuple = (0.0, 0.0, 0.0)
    rotor_sq_max: float = 0.0
    rotor_max_time: float = 0.0
    rotor_max: int = 1
    rotor_sq_min: float = 0.0
    rotor_min_time: float = 0.0
    rotor_min: int = 1
    rotor_limits: tuple = (0.0, math.inf)

    @property
    def feasible(self) -> bool:
        """Whether thrust, tilt and every rotor's speed stay within their limits and the
        vertical force is positive."""
        lo, hi = self.rotor_limits
        return (self.thrust <= self.thrust_limit and self.tilt <= self.tilt_limit
                and self.min_thrust > 0 and self.rotor_sq_max <= hi and self.rotor_sq_min >= lo)

    def problems(self) -> list:
        """What exceeds which limit, by how much (empty if feasible).

        Returns
        -------
        list of str
        """
        out, s = [], self.segment
        where = f"{s.name} (t = {s.start:g}..{s.end:g} s)"
        if self.thrust > self.thrust_limit:
            over = self.thrust - self.thrust_limit
            out.append(f"{where} needs {self.thrust:.3g} N of thrust at t = "
                       f"{self.thrust_time:.3g} s, {over:.3g} N "
                       f"({100 * over / self.thrust_limit:.0f} %) above the rotors' "
                       f"{self.thrust_limit:.3g} N")
        if self.tilt > self.tilt_limit:
            over = self.tilt - self.tilt_limit
            out.append(f"{where} needs a tilt of {math.degrees(self.tilt):.3g} deg at t = "
                       f"{self.tilt_time:.3g} s, {math.degrees(over):.3g} deg above the limit "
                       f"of {math.degrees(self.tilt_limit):.3g} deg")
        if self.min_thrust <= 0:
            out.append(f"{where} needs to fall faster than gravity (vertical force "
                       f"{self.min_thrust:.3g} N)")
        lo, hi = self.rotor_limits
        moments = ", ".join(f"{v:.3g}" for v in self.torque)
        if self.rotor_sq_max > hi:
            need, lim = math.sqrt(self.rotor_sq_max), math.sqrt(hi)
            out.append(f"{where} needs rotor {self.rotor_max} at {need:.4g} rad/s at t = "
                       f"{self.rotor_max_time:.3g} s for the thrust and the moments at once "
                       f"(moments up to {moments} N m), {need - lim:.3g} rad/s "
                       f"({100 * (need - lim) / lim:.0f} %) above omega_max = {lim:.4g} rad/s")
        if self.rotor_sq_min < lo:
            out.append(f"{where} needs rotor {self.rotor_min} at Omega^2 = "
                       f"{self.rotor_sq_min:.4g} rad^2/s^2 at t = {self.rotor_min_time:.3g} s "
                       f"for the thrust and the moments at once (moments up to {moments} N m), "
                       f"{lo - self.rotor_sq_min:.3g} rad^2/s^2 below omega_min^2 = {lo:.4g}"
                       + (" (a rotor cannot push)" if lo == 0 else ""))
        return out


@dataclass(frozen=True)
class Feasibility:
    """Result of :meth:`Trajectory.feasibility`: one :class:`SegmentCheck` per segment.

    Attributes
    ----------
    trajectory : str
        Its name.
    checks : tuple of SegmentCheck
    """

    trajectory: str
    checks: tuple

    @property
    def feasible(self) -> bool:
        """Whether every segment is feasible."""
        return all(c.feasible for c in self.checks)

    def problems(self) -> list:
        """Every limit exceeded, per segment (see :meth:`SegmentCheck.problems`).

        Returns
        -------
        list of str
        """
        return [p for c in self.checks for p in c.problems()]


class InfeasibleTrajectory(ValueError):
    """A trajectory the airframe cannot fly (the message names segments and excesses).

    Attributes
    ----------
    feasibility : Feasibility
    """

    def __init__(self, feasibility: Feasibility):
        self.feasibility = feasibility
        super().__init__(f"trajectory {feasibility.trajectory!r} is infeasible: "
                         + "; ".join(feasibility.problems()))


_REFERENCE_FIELDS = tuple(c.state for c in (_X, _Y, _Z)) + (_YAW.name,)
"""The Trajectory fields holding references (x, y, z, yaw)."""


@dataclass(frozen=True)
class Trajectory:
    """A trajectory in space: references of ``x, y, z`` and of the yaw.

    Parameters
    ----------
    x, y, z : Reference
        Position references [m].
    yaw : Reference, optional
        Yaw reference [rad] (default: constant 0).
    name : str
    duration : float
        Length of the mission [s] (the default horizon of :meth:`scenario`).
    segments : tuple of Segment
        Named parts (what :meth:`feasibility` reports).
    waypoints : tuple of tuple, optional
        Points the trajectory rests at, with the time it reaches each:
        ``((t, x, y, z), ...)`` (for the arrival metrics of
        :mod:`quadctl.tracking`).

    Examples
    --------
    >>> tr = waypoints([(0, 0, 1), (1, 0, 1), (1, 1, 2)], speed=0.5)
    >>> [s.name for s in tr.segments]
    ['segment 1 (waypoint 1 -> 2)', 'segment 2 (waypoint 2 -> 3)']
    >>> tr(tr.duration).round(12).tolist()
    [1.0, 1.0, 2.0]
    """

    x: Reference
    y: Reference
    z: Reference
    yaw: Reference = field(default_factory=Constant)
    name: str = "trajectory"
    duration: float = 10.0
    segments: tuple = ()
    waypoints: tuple = ()

    def __post_init__(self):
        for n in _REFERENCE_FIELDS:
            if not isinstance(getattr(self, n), Reference):
                raise TypeError(f"Trajectory.{n} must be a Reference, got "
                                f"{type(getattr(self, n)).__name__}")
        d = _num("Trajectory.duration", self.duration)
        if not (d > 0 and math.isfinite(d)):
            raise ValueError(f"Trajectory.duration must be positive and finite, got {d!r}")
        object.__setattr__(self, "duration", d)
        segs = tuple(self.segments) or (Segment("whole trajectory", 0.0, d),)
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "waypoints", tuple(tuple(float(v) for v in w)
                                                    for w in self.waypoints))

    def references(self) -> dict:
        """The references as a Scenario wants them (state name -> Reference).

        Returns
        -------
        dict
            ``"x", "y", "z", "psi"`` -> Reference.
        """
        return {_X.state: self.x, _Y.state: self.y, _Z.state: self.z, _YAW.state: self.yaw}

    def __call__(self, t, order: int = 0) -> np.ndarray:
        """Position (or its ``order``-th derivative) at times ``t``.

        Parameters
        ----------
        t : float or array_like
            [s].
        order : int
            Derivative order (exact, by AD).

        Returns
        -------
        numpy.ndarray
            Shape (3,) for a scalar ``t``, else ``(len(t), 3)``: ``x, y, z``
            [m / s**order].
        """
        cols = [np.atleast_1d(r(t, order)) for r in (self.x, self.y, self.z)]
        out = np.stack(cols, axis=-1)
        return out[0] if np.ndim(t) == 0 else out

    def initial_state(self) -> dict:
        """Hover at the trajectory's start (position and yaw).

        Returns
        -------
        dict
            State name -> value, for :class:`~quadctl.Scenario` ``x0``.
        """
        p = self(0.0)
        return {_X.state: float(p[0]), _Y.state: float(p[1]), _Z.state: float(p[2]),
                _YAW.state: float(self.yaw(0.0))}

    def scenario(self, t_final: float | None = None, *, dt: float = 1e-3, disturbances=(),
                 params=None, check=True, tilt_max: float = math.radians(35.0),
                 name: str | None = None, cost=None) -> Scenario:
        """A Scenario flying this trajectory from hover at its start.

        Its cost, what a run integrates when its caller names none, is the
        tracking cost (:meth:`~quadctl.costs.Cost.tracking`, the ISE of the
        position errors ``x, y, z``), not eq 5.1: eq 5.1 scores roll and
        pitch against the hover attitude, which the vehicle must leave to
        follow the path.

        Parameters
        ----------
        t_final : float, optional
            Horizon [s]; default :attr:`duration` rounded up to whole steps.
        dt : float
            Step [s].
        disturbances : sequence of Disturbance
        params : QuadrotorParams, optional
            The plant's parameters (also what the feasibility check uses).
        check : bool
            Refuse an infeasible trajectory (:meth:`check`) before flying.
        tilt_max : float
            Tilt limit of the check [rad] (the position loop's, 35 degrees by default).
        name : str, optional
            Default: the trajectory's name.
        cost : Cost or str, optional
            The scenario's ``cost`` (its
            :attr:`~quadctl.scenarios.Scenario.default_cost`); default
            :meth:`Cost.tracking() <quadctl.costs.Cost.tracking>`.

        Returns
        -------
        Scenario

        Raises
        ------
        InfeasibleTrajectory
            If ``check`` and the trajectory exceeds the airframe's limits.

        Examples
        --------
        >>> sc = circle(radius=1.0, period=8.0).scenario()
        >>> sc.t_final, sc.x0[8], sc.x0[6], sc.default_cost.name
        (10.0, 1.0, 1.0, 'tracking ISE (x, y, z)')
        """
        if check:
            self.check(params, tilt_max=tilt_max)
        if t_final is None:
            t_final = math.ceil(self.duration / dt - 1e-9) * dt
        return Scenario(x0=self.initial_state(), references=self.references(), t_final=t_final,
                        dt=dt, disturbances=disturbances, params=params,
                        name=name or self.name,
                        cost=Cost.tracking() if cost is None else cost)

    def feasibility(self, params=None, *, tilt_max: float = math.radians(35.0),
                    samples_per_second: int = 200) -> Feasibility:
        """What the trajectory asks of the airframe, segment by segment.

        The force needed is ``F = m (p'' + g e3) + Kt p'`` (drag of the
        model); four equally loaded rotors give it at
        ``Omega = sqrt(|F| / (4 Kf))``, so the thrust limit is ``4 Kf
        omega_max^2``, and the tilt is ``atan(|F_h| / F_z)``.

        The rotors must also turn the airframe: the attitude that points the
        thrust along ``F`` at the trajectory's yaw (the position loop's
        ``theta_d = atan2(a1, F_z)``, ``phi_d = atan2(a2, sqrt(a1^2 +
        F_z^2))``), and its first and second time derivatives (exact, from
        the trajectory's jerk and snap and the yaw's derivatives), give the
        moments ``l U2, l U3, U4`` through the model's rotational dynamics
        (:meth:`~quadctl.QuadrotorModel.rotational_acceleration`, the
        gyroscopic term with the rotor speeds of the previous of three
        fixed-point passes).  The squared rotor speeds ``Omega^2 = M^-1 (U1,
        U2, U3, U4)`` (eq 3.27, ``U1 = |F|``) must all lie in
        ``[omega_min^2, omega_max^2]``: thrust and moments at once.  A
        rest-to-rest minimum-jerk segment's snap is impulsive at its ends
        (the jerk jumps there); the samples see the polynomial's snap
        inside the segment.

        Parameters
        ----------
        params : QuadrotorParams, optional
            Default: Table 3.1 (with its ideal rotors, ``omega_max = inf``).
        tilt_max : float
            Tilt limit [rad].
        samples_per_second : int
            Sampling density of the check.

        Returns
        -------
        Feasibility

        Examples
        --------
        >>> from quadctl import QuadrotorParams
        >>> f = figure_eight().feasibility(QuadrotorParams(omega_max=320.0))
        >>> f.feasible, round(float(f.checks[1].thrust), 2)
        (True, 6.43)
        """
        P = params if params is not None else QuadrotorParams()
        if not isinstance(P, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams or None, got {type(P).__name__}")
        tilt_max = _num("tilt_max", tilt_max)
        if not 0 < tilt_max < math.pi / 2:
            raise ValueError(f"tilt_max must be in (0, pi/2) rad, got {tilt_max!r}")
        if not is_int(samples_per_second) or samples_per_second < 1:
            raise ValueError(f"samples_per_second must be a positive int, got "
                             f"{samples_per_second!r}")
        checks = []
        limit = 4 * P.Kf * P.omega_max**2 if math.isfinite(P.omega_max) else math.inf
        drag = np.array([P.kt_x, P.kt_y, P.kt_z])
        wrench = _wrench_needed(P)
        rotor_limits = (P.omega_min**2, P.omega_max**2)
        for s in self.segments:
            n = max(2, int(math.ceil((s.end - s.start) * samples_per_second)) + 1)
            t = np.linspace(s.start, s.end, n)
            v, a = self(t, 1), self(t, 2)
            F = P.mass * (a + np.array([0.0, 0.0, P.g])) + drag * v
            T = np.linalg.norm(F, axis=1)
            tilt = np.arctan2(np.hypot(F[:, 0], F[:, 1]), F[:, 2])
            i, j = int(np.argmax(T)), int(np.argmax(tilt))
            yaw = np.stack([np.atleast_1d(self.yaw(t, o)) * np.ones(n) for o in range(3)])
            U, W2 = (M.full() for M in wrench.map(n)(v.T, a.T, self(t, 3).T,
                                                          self(t, 4).T, yaw))
            im, jm = np.unravel_index(np.argmax(W2), W2.shape)
            il, jl = np.unravel_index(np.argmin(W2), W2.shape)
            l = P.arm_length
            torque = tuple(float(v) for v in np.abs(U[1:] * [[l], [l], [1.0]]).max(axis=1))
            checks.append(SegmentCheck(
                s, float(T[i]), float(t[i]), limit, float(tilt[j]), float(t[j]), tilt_max,
                float(F[:, 2].min()), torque, float(W2[im, jm]), float(t[jm]), int(im) + 1,
                float(W2[il, jl]), float(t[jl]), int(il) + 1, rotor_limits))
        return Feasibility(self.name, tuple(checks))

    def check(self, params=None, *, tilt_max: float = math.radians(35.0)) -> Feasibility:
        """:meth:`feasibility`, raising if the trajectory is infeasible.

        Parameters
        ----------
        params : QuadrotorParams, optional
        tilt_max : float

        Returns
        -------
        Feasibility

        Raises
        ------
        InfeasibleTrajectory
            Naming each segment that exceeds a limit and by how much.

        Examples
        --------
        >>> from quadctl import QuadrotorParams
        >>> fast = figure_eight(period=2.0)
        >>> fast.check(QuadrotorParams(omega_max=320.0))
        Traceback (most recent call last):
        ...
        quadctl.trajectories.InfeasibleTrajectory: trajectory 'figure-eight' is infeasible: ...
        """
        f = self.feasibility(params, tilt_max=tilt_max)
        if not f.feasible:
            raise InfeasibleTrajectory(f)
        return f


def _wrench_needed(P: QuadrotorParams) -> ca.Function:
    """``(v, a, j, s, yaw) -> (U, Omega^2)``: the wrench that flies a trajectory sample.

    ``v, a, j, s`` are the position's first four derivatives (3 x 1 each),
    ``yaw`` the yaw and its first two derivatives; ``U = (|F|, U2, U3,
    U4)`` is the thrust along ``F`` and the moments that give the attitude
    pointing the thrust along ``F`` its second derivative (see
    :meth:`Trajectory.feasibility`); ``Omega^2 = M^-1 U`` (eq 3.27).
    """
    from .model import QuadrotorModel, mixer_matrix

    model = QuadrotorModel(P)
    p = ca.DM(P.to_vector())
    v, a, j, sn = (ca.SX.sym(n, 3) for n in ("v", "a", "j", "s"))
    yaw = ca.SX.sym("yaw", 3)
    kt = ca.DM([P.kt_x, P.kt_y, P.kt_z])
    # the attitude in symbols z = (F, psi) and their derivatives z1, z2
    z, z1, z2 = (ca.SX.sym(n, 4) for n in ("z", "z1", "z2"))
    Fs, psi = z[:3], z[3]
    a1 = Fs[0] * ca.cos(psi) + Fs[1] * ca.sin(psi)
    a2 = Fs[0] * ca.sin(psi) - Fs[1] * ca.cos(psi)
    eta = ca.vertcat(ca.atan2(a2, ca.sqrt(a1**2 + Fs[2]**2)), ca.atan2(a1, Fs[2]), psi)
    eta1 = ca.jtimes(eta, z, z1)
    eta2 = ca.jtimes(eta1, ca.vertcat(z, z1), ca.vertcat(z1, z2))
    F = P.mass * (a + ca.DM([0.0, 0.0, P.g])) + kt * v
    F1, F2 = P.mass * j + kt * a, P.mass * sn + kt * j          # F', F''
    eta, eta1, eta2 = ca.substitute([eta, eta1, eta2], [z, z1, z2],
                                    [ca.vertcat(F, yaw[0]), ca.vertcat(F1, yaw[1]),
                                     ca.vertcat(F2, yaw[2])])
    x = ca.SX.zeros(model.nx)
    for i in range(3):                     # phi, dphi, theta, dtheta, psi, dpsi (eq 3.25)
        x[2 * i], x[2 * i + 1] = eta[i], eta1[i]
    T = ca.norm_2(F)
    Um, omega_r = ca.SX.sym("U", 3), ca.SX.sym("omega_r")
    acc = model.rotational_acceleration(x, ca.vertcat(T, Um), omega_r, p)
    A = ca.jacobian(acc, Um)                                   # acc is affine in the moments
    b = ca.substitute(acc, Um, ca.DM.zeros(3))
    Minv = ca.DM(np.linalg.inv(mixer_matrix(P.Kf, P.Km)))
    orr = ca.SX(0)
    for _ in range(3):                     # the gyroscopic term: a fixed point in Omega
        U = ca.vertcat(T, ca.substitute(ca.solve(A, eta2 - b), omega_r, orr))
        W2 = ca.mtimes(Minv, U)
        W = ca.sqrt(ca.fmax(W2, 0))
        orr = -W[0] + W[1] - W[2] + W[3]
    return ca.Function("qc_wrench_needed", [v, a, j, sn, yaw], [U, W2],
                       ["v", "a", "j", "s", "yaw"], ["U", "Omega2"])


# =============================================================================
# constructors
# =============================================================================
def _point(p, name):
    try:
        a = np.asarray(p, dtype=float).ravel()
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a point (x, y, z) [m], got {p!r}") from None
    if a.size != 3 or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite point (x, y, z) [m], got {p!r}")
    return a


def hover(point=(0.0, 0.0, 1.0), duration: float = 5.0, *, yaw: float = 0.0) -> Trajectory:
    """Hold a point.

    Parameters
    ----------
    point : (x, y, z)
        [m].
    duration : float
        [s].
    yaw : float
        [rad].

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> hover((1, 2, 3))(4.0).tolist()
    [1.0, 2.0, 3.0]
    """
    p = _point(point, "point")
    return Trajectory(*(Constant(float(v)) for v in p), yaw=Constant(_num("yaw", yaw)),
                      name="hover", duration=duration,
                      waypoints=((0.0, *p.tolist()),))


def waypoints(points, *, durations=None, speed: float | None = None, dwell: float = 0.0,
              start: float = 0.0, kind: str = "minimum_snap", yaw: float = 0.0,
              name: str = "waypoints") -> Trajectory:
    """Waypoints joined by rest-to-rest minimum-snap (or minimum-jerk) segments.

    Parameters
    ----------
    points : sequence of (x, y, z)
        At least two [m]; the first is the start.
    durations : sequence of float, optional
        Duration of each segment [s] (``len(points) - 1`` of them).
    speed : float, optional
        Instead of ``durations``: the peak speed [m/s] of each segment
        (``T = c |delta| / speed``, ``c = 35/16`` for minimum snap, ``15/8``
        for minimum jerk; at least 0.5 s).
    dwell : float
        Rest at each waypoint before leaving it [s] (also after the last).
    start : float
        Time the first segment starts [s].
    kind : {"minimum_snap", "minimum_jerk"}
    yaw : float
        Constant yaw [rad].
    name : str

    Returns
    -------
    Trajectory
        Segments named ``"segment i (waypoint i -> i+1)"``; :attr:`Trajectory.waypoints`
        holds the arrival times.

    Examples
    --------
    >>> tr = waypoints([(0, 0, 1), (2, 0, 1)], durations=[4.0], kind="minimum_jerk")
    >>> float(tr(2.0)[0]), float(tr(2.0, 1)[0])     # halfway, at the peak speed 15/8 * 2/4
    (1.0, 0.9375)
    """
    kinds = {"minimum_snap": MinimumSnap, "minimum_jerk": MinimumJerk}
    if kind not in kinds:
        raise ValueError(f"kind must be one of {list(kinds)}, got {kind!r}")
    cls = kinds[kind]
    pts = [_point(p, f"points[{i}]") for i, p in enumerate(points)]
    if len(pts) < 2:
        raise ValueError(f"waypoints need at least two points, got {len(pts)}")
    if len(pts) - 1 > MAX_SEGMENTS:
        raise ValueError(f"at most {MAX_SEGMENTS + 1} waypoints, got {len(pts)}")
    nseg = len(pts) - 1
    if (durations is None) == (speed is None):
        raise ValueError("give either durations or speed")
    if durations is not None:
        Ts = [_num(f"durations[{i}]", d) for i, d in enumerate(durations)]
        if len(Ts) != nseg:
            raise ValueError(f"durations needs {nseg} entries (one per segment), got {len(Ts)}")
    else:
        speed = _num("speed", speed)
        if not speed > 0:
            raise ValueError(f"speed must be positive, got {speed!r}")
        Ts = [max(0.5, _PEAK_SPEED[cls] * float(np.linalg.norm(b - a)) / speed)
              for a, b in zip(pts[:-1], pts[1:])]
    dwell, t = _num("dwell", dwell), _num("start", start)
    if dwell < 0:
        raise ValueError(f"dwell must be >= 0, got {dwell!r}")
    segs, names, arrivals = [], [], [(t, *pts[0].tolist())]
    for i, T in enumerate(Ts):
        if not T > 0:
            raise ValueError(f"durations[{i}] must be positive, got {T!r}")
        t0 = t + dwell if i else t
        segs.append((t0, T))
        names.append(Segment(f"segment {i + 1} (waypoint {i + 1} -> {i + 2})", t0, t0 + T))
        t = t0 + T
        arrivals.append((t, *pts[i + 1].tolist()))
    refs = []
    for a in range(3):
        refs.append(cls(float(pts[0][a]), tuple((t0, T, float(pts[i + 1][a] - pts[i][a]))
                                                for i, (t0, T) in enumerate(segs))))
    return Trajectory(*refs, yaw=Constant(_num("yaw", yaw)), name=name, duration=t + dwell,
                      segments=tuple(names), waypoints=tuple(arrivals))


def steps(points, *, hold: float = 3.0, rise: float = 1.0, yaw: float = 0.0,
          name: str = "steps") -> Trajectory:
    """Position steps: jump (in ``rise`` seconds, minimum snap) and hold, point after point.

    Parameters
    ----------
    points : sequence of (x, y, z)
        Start, then each setpoint [m].
    hold : float
        Time at each point [s] (before the first step and after each).
    rise : float
        Duration of each step's transition [s].
    yaw : float
    name : str

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> tr = steps([(0, 0, 1), (1, 0, 1)], hold=2.0, rise=1.0)
    >>> tr.duration, tr(1.0).tolist(), tr(4.0).tolist()
    (5.0, [0.0, 0.0, 1.0], [1.0, 0.0, 1.0])
    """
    pts = list(points)
    if not (is_real(rise) and math.isfinite(rise) and rise > 0):
        raise ValueError(f"rise must be a positive time [s], got {rise!r}")
    if not (is_real(hold) and math.isfinite(hold) and hold >= 0):
        raise ValueError(f"hold must be a time >= 0 [s], got {hold!r}")
    return waypoints(pts, durations=[rise] * (len(pts) - 1), dwell=hold, start=hold,
                     yaw=yaw, name=name)


def _periodic_segments(warmup, period, laps):
    segs = [Segment("warm-up", 0.0, warmup)] if warmup > 0 else []
    for i in range(laps):
        segs.append(Segment(f"lap {i + 1}", warmup + i * period, warmup + (i + 1) * period))
    return tuple(segs)


def _periodic_args(period, laps, warmup):
    period = _num("period", period)
    if not period > 0:
        raise ValueError(f"period must be positive, got {period!r}")
    if not is_int(laps) or laps < 1:
        raise ValueError(f"laps must be a positive int, got {laps!r}")
    laps = int(laps)
    warmup = _num("warmup", warmup)
    if warmup < 0:
        raise ValueError(f"warmup must be >= 0, got {warmup!r}")
    return period, laps, warmup


def circle(radius: float = 1.0, period: float = 8.0, *, center=(0.0, 0.0, 1.0), laps: int = 1,
           warmup: float = 2.0, yaw: float = 0.0, name: str = "circle") -> Trajectory:
    """A horizontal circle, counter-clockwise from ``center + (radius, 0, 0)``.

    Parameters
    ----------
    radius : float
        [m].
    period : float
        Time per lap [s] once warmed up.
    center : (x, y, z)
        [m].
    laps : int
    warmup : float
        Time to reach full speed from hover [s] (see :class:`Periodic`).
    yaw : float
    name : str

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> tr = circle(1.0, 8.0, warmup=0.0)
    >>> tr(2.0).round(12).tolist(), round(float(np.linalg.norm(tr(1.0, 1))), 6)
    ([0.0, 1.0, 1.0], 0.785398)
    """
    period, laps, warmup = _periodic_args(period, laps, warmup)
    r = _num("radius", radius)
    c = _point(center, "center")
    f = 1.0 / period
    return Trajectory(Periodic(r, f, math.pi / 2, c[0], 0.0, warmup),
                      Periodic(r, f, 0.0, c[1], 0.0, warmup),
                      Constant(float(c[2])), yaw=Constant(_num("yaw", yaw)), name=name,
                      duration=warmup + laps * period,
                      segments=_periodic_segments(warmup, period, laps))


def figure_eight(width: float = 2.0, height: float = 1.0, period: float = 8.0, *,
                 center=(0.0, 0.0, 1.0), laps: int = 1, warmup: float = 2.0, yaw: float = 0.0,
                 name: str = "figure-eight") -> Trajectory:
    """A horizontal figure-eight (a Lissajous 1:2 curve) through ``center``.

    ``x = x_c + (width/2) sin(2 pi tau / period)``,
    ``y = y_c + (height/2) sin(4 pi tau / period)``.

    Parameters
    ----------
    width, height : float
        Extent along x and y [m] (2 m x 1 m by default).
    period : float
        Time per figure-eight [s] (8 s by default).
    center : (x, y, z)
        [m].
    laps : int
    warmup : float
        Time to reach full speed from hover [s].
    yaw : float
    name : str

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> tr = figure_eight(warmup=0.0)
    >>> (tr(2.0).round(12) + 0.0).tolist(), (tr(4.0).round(12) + 0.0).tolist()
    ([1.0, 0.0, 1.0], [0.0, 0.0, 1.0])
    """
    period, laps, warmup = _periodic_args(period, laps, warmup)
    c = _point(center, "center")
    f = 1.0 / period
    return Trajectory(Periodic(_num("width", width) / 2, f, 0.0, c[0], 0.0, warmup),
                      Periodic(_num("height", height) / 2, 2 * f, 0.0, c[1], 0.0, warmup),
                      Constant(float(c[2])), yaw=Constant(_num("yaw", yaw)), name=name,
                      duration=warmup + laps * period,
                      segments=_periodic_segments(warmup, period, laps))


def helix(radius: float = 1.0, period: float = 8.0, climb: float = 0.25, *,
          center=(0.0, 0.0, 1.0), laps: int = 2, warmup: float = 2.0, yaw: float = 0.0,
          name: str = "helix") -> Trajectory:
    """A climbing circle: :func:`circle` with ``z = z_c + climb tau``.

    Parameters
    ----------
    radius, period : float
        As :func:`circle`.
    climb : float
        Climb rate [m/s] once warmed up.
    center : (x, y, z)
        Centre of the first lap's start [m].
    laps, warmup, yaw, name
        As :func:`circle`.

    Returns
    -------
    Trajectory

    Examples
    --------
    >>> tr = helix(climb=0.5, warmup=0.0)
    >>> round(float(tr(8.0)[2]), 12), float(tr(8.0, 1)[2])
    (5.0, 0.5)
    """
    period, laps, warmup = _periodic_args(period, laps, warmup)
    c = _point(center, "center")
    f = 1.0 / period
    return Trajectory(Periodic(_num("radius", radius), f, math.pi / 2, c[0], 0.0, warmup),
                      Periodic(_num("radius", radius), f, 0.0, c[1], 0.0, warmup),
                      Periodic(0.0, f, 0.0, c[2], _num("climb", climb), warmup),
                      yaw=Constant(_num("yaw", yaw)), name=name,
                      duration=warmup + laps * period,
                      segments=_periodic_segments(warmup, period, laps))
