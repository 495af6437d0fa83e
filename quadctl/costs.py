"""Tuning costs: integral error criteria over the four controlled channels.

Every cost is ``J = int_0^T L(t) dt`` with

``L = sum_c w_c rho(e_c(t), t) + effort * sum_j (U_j - U_hover,j)^2``,

``e_c = r_c - y_c`` for the channels ``phi, theta, psi`` [rad] and ``z`` [m],
and ``rho`` one of ``e^2`` (ISE), ``|e|`` (IAE), ``t |e|`` (ITAE) or
``t e^2`` (ITSE).  ``U`` is the applied wrench and ``U_hover = (m g, 0, 0, 0)``.

The thesis's fitness eq 5.1, ``F = 0.25 (e_phi^2 + e_theta^2 + e_psi^2 +
e_z^2)``, is an instantaneous sum of squares; the thesis does not say how it
is accumulated over the run.  quadctl integrates it over the horizon
(``"thesis"`` = ISE with weights 0.25), which is the sum of squared errors
over the samples times the sample time.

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

__all__ = ["Cost", "COST_KINDS", "get_cost"]

_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy >= 2.0, else its older name

COST_KINDS = ("ise", "iae", "itae", "itse")
_CHANNELS: tuple[str, ...] = _channels.state_names(_channels.ATTITUDE_ALTITUDE)
"""States whose errors a cost weighs (roll, pitch, yaw, altitude), in weight-vector order."""


def _default_weights():
    return {c: 0.25 for c in _CHANNELS}


@dataclass(frozen=True)
class Cost:
    """An integral error criterion (see the module docstring).

    Parameters
    ----------
    kind : {"ise", "iae", "itae", "itse"}
        The error penalty ``rho``: ``e^2``, ``|e|``, ``t |e|`` or ``t e^2``
        (``t`` in s from the start of the run).  Default ``"ise"``.
    weights : dict, optional
        Channel (``"phi", "theta", "psi", "z"`` or ``"roll"``...) -> weight
        (>= 0); missing channels weigh 0.  Default 0.25 each (eq 5.1).
        Angle errors are in rad and the altitude error in m, so a weight
        converts ``rad^2 s`` (ISE) or ``m^2 s`` into cost units.  Stored
        normalized: one entry per channel ``phi, theta, psi, z``.
    effort : float
        Weight (>= 0) of the control-effort term (applied wrench deviation
        from hover, squared, in N^2 and (N m)^2).  Default 0.
    name : str, optional
        Label in tables; default ``kind.upper()``.

    Notes
    -----
    Only ``kind`` is structural: the weights and the effort weight are
    numbers handed to the compiled closed loop, so costs of one kind share
    a compiled loop.

    Examples
    --------
    >>> Cost.thesis().kind, Cost.thesis().weights["z"]
    ('ise', 0.25)
    >>> Cost("itae", weights={"roll": 1.0}).weight_vector().tolist()
    [1.0, 0.0, 0.0, 0.0, 0.0]
    """

    kind: str = "ise"
    weights: dict = field(default_factory=_default_weights)
    effort: float = 0.0
    name: str = ""

    def __post_init__(self):
        _v.choice(self.kind, "Cost.kind", COST_KINDS)
        valid = [n for c in _channels.channels(_channels.ATTITUDE_ALTITUDE) for n in c.names]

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

    def weight_vector(self) -> np.ndarray:
        """``[w_phi, w_theta, w_psi, w_z, effort]`` as handed to the compiled loop.

        Returns
        -------
        numpy.ndarray
            Shape ``(5,)``: the ``w`` argument of :meth:`integrand`.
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
            Errors ``r - y``, shape (4,): ``phi, theta, psi`` [rad] and
            ``z`` [m].
        dU : casadi.SX
            Applied wrench minus hover, ``U - (m g, 0, 0, 0)``, shape (4,)
            [N, N, N, N m].
        w : casadi.SX
            Weight vector, shape (5,), laid out as :meth:`weight_vector`
            (a symbol, so that weights need no recompilation).

        Returns
        -------
        casadi.SX
            The scalar integrand ``L``.

        Examples
        --------
        >>> import casadi as ca
        >>> t, e, dU, w = (ca.SX.sym(n, k) for n, k in (("t", 1), ("e", 4), ("dU", 4), ("w", 5)))
        >>> c = Cost("itae")
        >>> L = ca.Function("L", [t, e, dU, w], [c.integrand(t, e, dU, w)])
        >>> round(float(L(2.0, [0.1, 0, 0, -0.5], [0, 0, 0, 0], c.weight_vector())), 12)
        0.3
        """
        if self.kind == "ise":
            rho = e**2
        elif self.kind == "iae":
            rho = ca.fabs(e)
        elif self.kind == "itae":
            rho = t * ca.fabs(e)
        else:
            rho = t * e**2
        return ca.dot(w[:4], rho) + w[4] * ca.sumsqr(dU)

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
        L = w[:4] @ rho
        if self.effort:
            p = result.params
            dU = result.wrench - np.array([p.mass * p.g, 0, 0, 0])
            L = L + self.effort * np.sum(dU**2, axis=1)
        if not np.all(np.isfinite(L)):
            return math.inf  # a non-finite sample is divergence, never a NaN cost
        J = float(_trapezoid(L, t))
        return J if math.isfinite(J) else math.inf


def get_cost(cost) -> Cost:
    """A :class:`Cost` from a name (``"thesis"``, ``"ise"``, ``"iae"``,
    ``"itae"``, ``"itse"``) or a Cost.

    Parameters
    ----------
    cost : str or Cost
        ``"thesis"`` (:meth:`Cost.thesis`), one of :data:`COST_KINDS` (that
        kind with the default weights), or a :class:`Cost` (returned as is).

    Returns
    -------
    Cost

    Examples
    --------
    >>> get_cost("iae").name, get_cost("thesis").name
    ('IAE', 'eq 5.1 (integrated)')
    """
    if isinstance(cost, Cost):
        return cost
    if cost == "thesis":
        return Cost.thesis()
    if isinstance(cost, str) and cost in COST_KINDS:
        return Cost(cost)
    raise ValueError(f"cost must be a Cost or one of {('thesis',) + COST_KINDS}, got {cost!r}")
