"""Tuning and run costs: integral error criteria over the controlled channels.

Every cost is ``J = int_0^T L(t) dt`` with

``L = sum_c w_c rho(e_c(t), t) + effort * sum_j (U_j - U_hover,j)^2``,

``e_c = r_c - y_c`` for the channels ``phi, theta, psi`` [rad] and ``z, x,
y`` [m], and ``rho`` one of ``e^2`` (ISE), ``|e|`` (IAE), ``t |e|`` (ITAE)
or ``t e^2`` (ITSE).  ``U`` is the applied wrench and ``U_hover = (m g, 0, 0,
0)``.  A channel's weight defaults to 0 for ``x`` and ``y``.

Two costs are named:

* :meth:`Cost.thesis` (``"thesis"``): the thesis's fitness eq 5.1, ``F =
  0.25 (e_phi^2 + e_theta^2 + e_psi^2 + e_z^2)``, an instantaneous sum of
  squares; the thesis does not say how it is accumulated over the run.
  quadctl integrates it over the horizon (ISE with weights 0.25), which is
  the sum of squared errors over the samples times the sample time.  It is
  the cost of an attitude or altitude experiment (the chapter-5 recoveries).
* :meth:`Cost.tracking` (``"tracking"``): the ISE of the position errors
  ``x, y, z`` with weight 1 each [m^2 s], the cost of a run that flies
  somewhere.  Eq 5.1 scores roll and pitch against their references, which a
  position scenario leaves at 0 while the vehicle must tilt to follow its
  path, so on a trajectory eq 5.1 measures the tilt the path needs, not how
  well it is followed.

A run whose caller names no cost integrates its scenario's
:attr:`~quadctl.scenarios.Scenario.default_cost`: the scenario's own
``cost`` if it has one, the tracking cost if its ``x`` or ``y`` reference
moves (every :meth:`~quadctl.trajectories.Trajectory.scenario`), else eq
5.1.  An explicit ``cost=`` always wins.

Inside a compiled closed loop the integral is an extra state integrated by
the same RK4 steps as the plant, so a tuning run's cost is exactly the cost
of the corresponding simulation.  :meth:`Cost.evaluate` integrates a sampled
:class:`~quadctl.simulation.SimulationResult` with the trapezoidal rule
(agreeing with the in-loop value to O(dt^2)).  A diverged run costs ``inf``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import _validate as _v
from . import channels as _channels

__all__ = ["Cost", "COST_KINDS", "COST_NAMES", "COST_STATES", "get_cost"]

_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy >= 2.0, else its older name

COST_KINDS = ("ise", "iae", "itae", "itse")
COST_NAMES = ("thesis", "tracking")
"""The named costs of :func:`get_cost`: :meth:`Cost.thesis`, :meth:`Cost.tracking`."""
_THESIS_CHANNELS: tuple[str, ...] = _channels.state_names(_channels.ATTITUDE_ALTITUDE)
"""The thesis's four channels (roll, pitch, yaw, altitude), first in weight-vector order."""
_CHANNELS: tuple[str, ...] = tuple(c.state for c in _channels.CHANNELS)
"""States whose errors a cost weighs (every channel: roll, pitch, yaw, altitude, then x,
y), in weight-vector order."""
COST_STATES = _CHANNELS
"""The states a cost weighs, in the order of :meth:`Cost.weight_vector` (public name)."""
_N4 = len(_THESIS_CHANNELS)
_N = len(_CHANNELS)


def _default_weights():
    return {c: 0.25 for c in _THESIS_CHANNELS}


@dataclass(frozen=True)
class Cost:
    """An integral error criterion (see the module docstring).

    Parameters
    ----------
    kind : {"ise", "iae", "itae", "itse"}
        The error penalty ``rho``: ``e^2``, ``|e|``, ``t |e|`` or ``t e^2``
        (``t`` in s from the start of the run).  Default ``"ise"``.
    weights : dict, optional
        Channel (``"phi", "theta", "psi", "z", "x", "y"`` or ``"roll"``...)
        -> weight (>= 0); missing channels weigh 0.  Default 0.25 each for
        ``phi, theta, psi, z`` and 0 for ``x, y`` (eq 5.1).  Angle errors
        are in rad and position errors in m, so a weight converts ``rad^2
        s`` (ISE) or ``m^2 s`` into cost units.  Stored normalized: one
        entry per channel ``phi, theta, psi, z, x, y``.
    effort : float
        Weight (>= 0) of the control-effort term (applied wrench deviation
        from hover, squared, in N^2 and (N m)^2).  Default 0.
    name : str, optional
        Label in tables; default ``kind.upper()``.

    Notes
    -----
    The weights and the effort weight are numbers handed to the compiled
    closed loop, so costs of one kind share a compiled loop.  Two things
    are structural (:meth:`structure_key`): ``kind``, and whether ``x`` or
    ``y`` is weighed at all (:attr:`weighs_position`).  A cost that weighs
    neither reads only the four channels of eq 5.1, so a loop whose law
    ignores the horizontal position (the thesis's attitude and altitude
    PID) need not integrate ``x, dx, y, dy`` to compute it: the tuning
    path keeps its pruned states.  Eq 5.1 and the tracking cost, both ISE,
    are thus two compiled loops; every eq-5.1-like cost shares the first
    and every position-weighing ISE the second.

    Examples
    --------
    >>> Cost.thesis().kind, Cost.thesis().weights["z"], Cost.thesis().weights["x"]
    ('ise', 0.25, 0.0)
    >>> Cost("itae", weights={"roll": 1.0, "y": 2.0}).weight_vector().tolist()
    [1.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0]
    """

    kind: str = "ise"
    weights: dict = field(default_factory=_default_weights)
    effort: float = 0.0
    name: str = ""

    def __post_init__(self):
        _v.choice(self.kind, "Cost.kind", COST_KINDS)
        valid = list(dict.fromkeys(n for c in _channels.channels(_CHANNELS) for n in c.names))

        def resolve(k):
            c = _channels.state_name(k)
            if c not in _CHANNELS:
                raise ValueError(k)
            return c

        w = {}
        names = list(dict(self.weights))
        given = _v.mapping_keys(self.weights, "Cost.weights", valid, resolve=resolve)
        for (c, v), k in zip(given.items(), names):
            w[c] = _v.nonnegative(v, f"Cost.weights[{k!r}]")
        object.__setattr__(self, "weights", {c: w.get(c, 0.0) for c in _CHANNELS})
        object.__setattr__(self, "effort", _v.nonnegative(self.effort, "Cost.effort"))
        if not isinstance(self.name, str):
            raise TypeError(f"Cost.name must be a str, got {self.name!r}")
        if not self.name:
            object.__setattr__(self, "name", self.kind.upper())

    @property
    def weighs_position(self) -> bool:
        """Whether ``x`` or ``y`` has a positive weight (structural, see the Notes)."""
        return any(self.weights[c] > 0 for c in _CHANNELS[_N4:])

    @property
    def error_states(self) -> tuple[str, ...]:
        """The states whose errors :meth:`integrand` reads: ``phi, theta, psi, z``,
        and ``x, y`` if the cost :attr:`weighs_position`."""
        return _CHANNELS if self.weighs_position else _THESIS_CHANNELS

    def structure_key(self) -> tuple:
        """What of the cost shapes the compiled closed loop: ``(kind, weighs_position)``.

        Returns
        -------
        tuple
            Part of :func:`quadctl.closed_loop`'s cache key; the weights'
            values and the effort weight are not (they are numbers).

        Examples
        --------
        >>> Cost.thesis().structure_key(), Cost.tracking().structure_key()
        (('ise', False), ('ise', True))
        >>> Cost("ise", {"z": 3.0}).structure_key() == Cost.thesis().structure_key()
        True
        """
        return (self.kind, self.weighs_position)

    @classmethod
    def thesis(cls) -> "Cost":
        """Eq 5.1 integrated over the run: ISE with weights 0.25.

        Returns
        -------
        Cost
            ``Cost("ise", {phi, theta, psi, z: 0.25}, effort=0)``, named
            ``"eq 5.1 (integrated)"``.
        """
        return cls("ise", _default_weights(), 0.0, "eq 5.1 (integrated)")

    @classmethod
    def tracking(cls, yaw: float = 0.0) -> Cost:
        """The position-tracking cost: ISE of the errors ``x, y, z`` [m^2 s], weight 1 each.

        The default cost of a scenario that flies somewhere (a
        :meth:`~quadctl.trajectories.Trajectory.scenario`, or any scenario
        whose ``x`` or ``y`` reference moves).  Roll and pitch are not
        scored: their references are the hover attitude while the vehicle
        must tilt to follow the path (the position loop's own ``phi_d,
        theta_d`` are internal to the law).

        Parameters
        ----------
        yaw : float
            Weight (>= 0) of the yaw error [1/rad^2 in cost units]; default
            0, since a yaw error in rad and a position error in m need a
            length scale to add up that only the user can choose (e.g.
            ``yaw=0.25`` counts 1 rad like 0.5 m).

        Returns
        -------
        Cost
            ``Cost("ise", {x: 1, y: 1, z: 1, psi: yaw})``, named ``"tracking
            ISE (x, y, z)"`` (``"tracking ISE (x, y, z, psi)"`` with a yaw
            weight).

        Examples
        --------
        >>> c = Cost.tracking()
        >>> c.name, c.weight_vector().tolist()
        ('tracking ISE (x, y, z)', [0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0])
        >>> Cost.tracking(yaw=0.25).weights["psi"]
        0.25
        """
        yaw = _v.nonnegative(yaw, "Cost.tracking: yaw")
        name = "tracking ISE (x, y, z, psi)" if yaw else "tracking ISE (x, y, z)"
        return cls("ise", {"x": 1.0, "y": 1.0, "z": 1.0, "psi": yaw}, 0.0, name)

    def weight_vector(self) -> np.ndarray:
        """``[w_phi, w_theta, w_psi, w_z, w_x, w_y, effort]`` as handed to the compiled loop.

        Returns
        -------
        numpy.ndarray
            Shape ``(7,)``: the ``w`` argument of :meth:`integrand`.
        """
        return np.array([self.weights[c] for c in _CHANNELS] + [self.effort])

    # -- symbolic integrand ----------------------------------------------------
    def integrand(self, t, e, dU, w):
        """CasADi integrand ``L`` of the cost (see the module docstring).

        ``L = sum_c w_c rho(e_c, t) + w_effort |dU|^2``; the compiled closed
        loop integrates it as an extra state with the plant's RK4 steps.

        Parameters
        ----------
        t : casadi.SX
            Time [s] (scalar), used by ITAE and ITSE.
        e : casadi.SX
            Errors ``r - y`` of :attr:`error_states`: shape (4,), ``phi,
            theta, psi`` [rad] and ``z`` [m], or (6,) with ``x, y`` [m]
            (required if the cost :attr:`weighs_position`).
        dU : casadi.SX
            Applied wrench minus hover, ``U - (m g, 0, 0, 0)``, shape (4,)
            [N, N, N, N m].
        w : casadi.SX
            Weight vector, shape (7,), laid out as :meth:`weight_vector`
            (a symbol, so that weights need no recompilation).

        Returns
        -------
        casadi.SX
            The scalar integrand ``L``.

        Examples
        --------
        >>> import casadi as ca
        >>> t, e, dU, w = (ca.SX.sym(n, k) for n, k in (("t", 1), ("e", 6), ("dU", 4), ("w", 7)))
        >>> c = Cost("itae")
        >>> L = ca.Function("L", [t, e, dU, w], [c.integrand(t, e, dU, w)])
        >>> round(float(L(2.0, [0.1, 0, 0, -0.5, 3.0, 0], [0, 0, 0, 0], c.weight_vector())), 12)
        0.3
        """
        n = e.numel()
        if n not in (_N4, _N) or (n == _N4 and self.weighs_position):
            raise ValueError(f"Cost.integrand: e must hold the errors of {self.error_states} "
                             f"({len(self.error_states)} entries), got {n}")
        if self.kind == "ise":
            rho = e**2
        elif self.kind == "iae":
            rho = ca.fabs(e)
        elif self.kind == "itae":
            rho = t * ca.fabs(e)
        else:
            rho = t * e**2
        # the thesis's four channels, then (if given) x and y
        L = ca.dot(w[:_N4], rho[:_N4])
        if n == _N:
            L = L + ca.dot(w[_N4:_N], rho[_N4:_N])
        return L + w[_N] * ca.sumsqr(dU)

    # -- numeric evaluation on results -----------------------------------------
    def evaluate(self, result) -> float | np.ndarray:
        """Cost of a :class:`~quadctl.simulation.SimulationResult` (or a list of them).

        Parameters
        ----------
        result : SimulationResult or sequence of SimulationResult

        Returns
        -------
        float or numpy.ndarray
            ``inf`` for a diverged run and for a run with a non-finite
            sample (never NaN).
        """
        if isinstance(result, (list, tuple)):
            return np.array([self.evaluate(r) for r in result])
        if not all(hasattr(result, a) for a in ("t", "diverged", "reference", "__getitem__")):
            raise TypeError(f"Cost.evaluate needs a SimulationResult (or a list of them), got "
                            f"{type(result).__name__}")
        if result.diverged:
            return math.inf
        t = result.t
        e = np.stack([result.reference(c) - result[c] for c in _CHANNELS])
        w = self.weight_vector()
        if self.kind == "ise":
            rho = e**2
        elif self.kind == "iae":
            rho = np.abs(e)
        elif self.kind == "itae":
            rho = t * np.abs(e)
        else:
            rho = t * e**2
        L = w[:_N4] @ rho[:_N4]   # the four channels alone, unless x or y are weighed
        if np.any(w[_N4:_N]):
            L = L + w[_N4:_N] @ rho[_N4:_N]
        if self.effort:
            p = result.params
            dU = result.wrench - np.array([p.mass * p.g, 0, 0, 0])
            L = L + self.effort * np.sum(dU**2, axis=1)
        if not np.all(np.isfinite(L)):
            return math.inf  # a non-finite sample is divergence, never a NaN cost
        J = float(_trapezoid(L, t))
        return J if math.isfinite(J) else math.inf


def get_cost(cost) -> Cost:
    """A :class:`Cost` from a name (``"thesis"``, ``"tracking"``, ``"ise"``,
    ``"iae"``, ``"itae"``, ``"itse"``) or a Cost.

    Parameters
    ----------
    cost : str or Cost
        ``"thesis"`` (:meth:`Cost.thesis`), ``"tracking"``
        (:meth:`Cost.tracking`), one of :data:`COST_KINDS` (that kind with
        the default weights), or a :class:`Cost` (returned as is).

    Returns
    -------
    Cost

    Examples
    --------
    >>> get_cost("iae").name, get_cost("thesis").name, get_cost("tracking").name
    ('IAE', 'eq 5.1 (integrated)', 'tracking ISE (x, y, z)')
    """
    if isinstance(cost, Cost):
        return cost
    if cost == "thesis":
        return Cost.thesis()
    if cost == "tracking":
        return Cost.tracking()
    if isinstance(cost, str) and cost in COST_KINDS:
        return Cost(cost)
    raise ValueError(f"cost must be a Cost or one of {COST_NAMES + COST_KINDS}, got {cost!r}")
