"""Generic gain tuning: any controller, any scenarios, any cost, any optimizer.

:func:`tune` turns "which gains, within which bounds" into a vectorized
fitness over the optimizer's search space: each call receives the whole
swarm (or population) and evaluates it in one compiled batch simulation per
scenario (:func:`quadctl.evaluate_cost`).  The optimizer is anything with
the call shape of :func:`quadctl.pso`::

    method(func, bounds, *, popsize, maxiter, rng, callback, vectorized=True, **options)

so ``"pso"``, ``"apso"``, ``"de"`` (scipy's differential evolution) and user
functions are interchangeable.

A candidate whose cost comes back non-finite (NaN, +-inf: a diverged run)
is given the cost ``+inf``; the optimizer never sees a NaN.  Ctrl-C
(``KeyboardInterrupt``) during a tuning returns the best gains found so far
with ``TuningResult.interrupted`` set; interrupted before any candidate had a
finite cost, there is nothing to return and ``KeyboardInterrupt`` is raised
again, as for any Python computation stopped by Ctrl-C.

Gains valid for the integrator
------------------------------
The simulations are fixed-step RK4 (step ``dt`` of the scenario).  A
candidate whose closed loop has a pole the step cannot follow is judged by
integration error, not by its control (an optimizer finds and rewards such
gains).  So every candidate is checked before its cost counts, by this rule:
the closed loop is linearized at the scenario's equilibrium (its final
references, the plant parameters of the scenario, no disturbance; the
controller states solved so that the vector field vanishes), and for every
pole ``lambda`` with ``z = dt * lambda`` the *RK4 ratio*
``rho = |z| / r(arg z)`` is formed, ``r(theta)`` being the radius of RK4's
stability region ``|1 + z + z^2/2 + z^3/6 + z^4/24| <= 1`` in that direction
(2.785 on the negative real axis, 2*sqrt(2) on the imaginary axis; poles in
the right half plane use the imaginary-axis radius: their growth is the
simulation's business, not the step's).  A candidate is valid when the
largest ``rho`` is at most :data:`RK4_SAFETY` (0.9).  ``tune``'s
``integrator_check`` says what happens to the others: ``"reject"`` (cost
``+inf``, the default), ``"penalize"`` (cost times ``(rho / 0.9) ** 4``,
exploitable in principle, kept for searches that need a gradient towards
the region) or ``"off"``.  :func:`rk4_ratio` computes ``rho`` for a batch
of gains.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import _validate as _v
from ._progress import Progress
from .controllers.base import Controller
from .costs import get_cost
from .model import STATE_NAMES, QuadrotorModel
from .optimize._common import STATUS_INTERRUPTED as _STATUS_INTERRUPTED
from .scenarios import Scenario
from .simulation import evaluate_cost, simulate
from .simulation.rolls import call as call_function
from .tables import Table

__all__ = ["tune", "TuningResult", "GainSpace", "rk4_ratio", "RK4_SAFETY"]

RK4_SAFETY = 0.9
"""Largest admitted fraction of RK4's stability radius (see the module docstring)."""


@dataclass(frozen=True)
class GainSpace:
    """Which gains are tuned, within which bounds, on which scale.

    Parameters
    ----------
    bounds : dict
        Gain name -> ``(low, high)`` or ``(low, high, "log")``, in the
        gain's units (see its gains class).  On the log scale the optimizer
        searches ``log10(gain)``, so ``low > 0``.  Stored normalized as
        name -> ``(low, high, scale)`` with ``scale`` ``"linear"`` or
        ``"log"``.

    Examples
    --------
    >>> s = GainSpace({"roll_kp": (1, 100, "log"), "roll_kd": (0, 50)})
    >>> s.names, s.optimizer_bounds()
    (('roll_kp', 'roll_kd'), [(0.0, 2.0), (0.0, 50.0)])
    >>> s.to_gains([[1.0, 10.0]]).tolist()
    [[10.0, 10.0]]
    """

    bounds: dict

    def __post_init__(self):
        if not isinstance(self.bounds, dict) or not self.bounds:
            raise ValueError(f"space must be a non-empty dict name -> (low, high[, 'log']), "
                             f"got {self.bounds!r}")
        clean = {}
        for name, b in self.bounds.items():
            if not isinstance(name, str):
                raise TypeError(f"space: gain names must be str, got {name!r}")
            if not isinstance(b, (tuple, list)) or len(b) not in (2, 3):
                raise ValueError(f"space[{name!r}] must be (low, high) or (low, high, 'log'), "
                                 f"got {b!r}")
            lo = _v.real(b[0], f"space[{name!r}] low")
            hi = _v.real(b[1], f"space[{name!r}] high")
            scale = b[2] if len(b) == 3 else "linear"
            _v.choice(scale, f"space[{name!r}]: scale", ("linear", "log"))
            if not lo < hi:
                raise ValueError(f"space[{name!r}]: low must be < high, got {b!r}")
            if scale == "log" and lo <= 0:
                raise ValueError(f"space[{name!r}]: a log-scale bound must be positive, got {b!r}")
            clean[name] = (lo, hi, scale)
        object.__setattr__(self, "bounds", clean)

    @property
    def names(self) -> tuple:
        """Names of the tuned gains, in the order of the optimizer's coordinates."""
        return tuple(self.bounds)

    def optimizer_bounds(self) -> list:
        """Bounds in the optimizer's coordinates (``log10`` on log scales).

        Returns
        -------
        list of (float, float)
            One ``(low, high)`` per gain, in :attr:`names` order.
        """
        return [(math.log10(lo), math.log10(hi)) if s == "log" else (lo, hi)
                for lo, hi, s in self.bounds.values()]

    def to_gains(self, X) -> np.ndarray:
        """Optimizer coordinates ``(n, d)`` -> gain values ``(n, d)``.

        Parameters
        ----------
        X : array_like, shape (n, d) or (d,)
            Points in the optimizer's coordinates (``log10(gain)`` on log
            scales), columns in :attr:`names` order.

        Returns
        -------
        numpy.ndarray
            Shape ``(n, d)`` (a single point becomes one row): the gain
            values, in their own units.
        """
        X = self._matrix(X, "X")
        out = X.copy()
        for j, (_, _, s) in enumerate(self.bounds.values()):
            if s == "log":
                out[:, j] = 10.0 ** X[:, j]
        return out

    def _matrix(self, A, name):
        try:
            A = np.atleast_2d(np.asarray(A, dtype=float))
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be an array of real numbers, got {A!r}") from None
        if A.ndim != 2 or A.shape[1] != len(self.bounds):
            raise ValueError(f"{name} must have shape (n, {len(self.bounds)}) (columns "
                             f"{', '.join(self.names)}), got shape {A.shape}")
        return A

    def from_gains(self, G) -> np.ndarray:
        """Gain values -> optimizer coordinates (the inverse of :meth:`to_gains`).

        Parameters
        ----------
        G : array_like, shape (n, d) or (d,)
            Gain values, columns in :attr:`names` order (positive on log
            scales).

        Returns
        -------
        numpy.ndarray
            Shape ``(n, d)``.

        Examples
        --------
        >>> s = GainSpace({"roll_kp": (1, 100, "log"), "roll_kd": (0, 50)})
        >>> s.from_gains([100.0, 5.0]).tolist()
        [[2.0, 5.0]]
        """
        G = self._matrix(G, "G")
        out = G.copy()
        for j, (name, (_, _, s)) in enumerate(self.bounds.items()):
            if s == "log":
                if not np.all(G[:, j] > 0):
                    raise ValueError(f"G: {name} is on a log scale and must be positive, got "
                                     f"{G[:, j].tolist()}")
                out[:, j] = np.log10(G[:, j])
        return out


# ----------------------------------------------------------------------------
# the integrator check
# ----------------------------------------------------------------------------
_RADIUS = {}  # the RK4 stability radius on a grid of directions (computed once)
_JACOBIANS = {}  # id(field) -> (field, mapped Jacobian per batch size)


def _rk4_amplification(z):
    """``|R(z)|`` of RK4, ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``."""
    return np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)


def _rk4_radius_grid():
    """The radius of RK4's stability region on a grid of directions.

    For each direction ``th`` (1801 of them in ``[pi/2, pi]``) the last radius
    of the grid ``r = 1e-4 .. 3.5`` (35000 points) before the first where
    ``|R(r e^{i th})| > 1``.  The first crossing is found from the smallest
    positive root of ``|R(r e^{i th})|^2 - 1``, a polynomial in ``r``, and
    confirmed on the grid points around it; inside the region ``|R|`` is
    below 1 by far more than rounding, except along the imaginary axis
    itself, where ``e^{i pi/2}`` has a real part of 6e-17: that direction is
    evaluated on the whole grid.
    """
    th = np.linspace(0.5 * np.pi, np.pi, 1801)
    r = np.linspace(1e-4, 3.5, 35000)
    w = np.exp(1j * th)
    a = w[:, None] ** np.arange(5)[None, :] / np.array([1.0, 1.0, 2.0, 6.0, 24.0])
    c = np.zeros((th.size, 9))
    for j in range(5):
        for k in range(5):
            c[:, j + k] += (a[:, j] * np.conj(a[:, k])).real
    # |R|^2 - 1 = r (c1 + c2 r + ... + c8 r^7): the roots of the bracket
    comp = np.zeros((th.size, 7, 7))
    comp[:, 0, :] = -c[:, 7:0:-1] / c[:, 8:9]
    comp[:, 1:, :-1] = np.eye(6)
    roots = np.linalg.eigvals(comp)
    real = np.where((np.abs(roots.imag) < 1e-9) & (roots.real > 1e-3), roots.real, np.inf)
    i0 = np.clip(np.searchsorted(r, real.min(axis=1)) - 3, 0, r.size - 1)
    win = np.minimum(i0[:, None] + np.arange(7)[None, :], r.size - 1)
    out = _rk4_amplification(r[win] * w[:, None]) > 1.0
    first = np.where(out.any(axis=1), win[np.arange(th.size), out.argmax(axis=1)], r.size - 1)
    for i in np.flatnonzero(np.abs(w.real) < 1e-12):  # the imaginary axis: every point
        row = _rk4_amplification(r * w[i]) > 1.0
        first[i] = row.argmax() if row.any() else r.size - 1
    return th, r[np.maximum(first - 1, 0)]


def _rk4_radius(theta: np.ndarray) -> np.ndarray:
    """Radius of RK4's stability region in the direction ``theta`` (rad, in [0, pi])."""
    if "grid" not in _RADIUS:
        _RADIUS["grid"] = _rk4_radius_grid()
    th, rad = _RADIUS["grid"]
    return np.interp(np.maximum(theta, 0.5 * np.pi), th, rad)


def _jacobian(cl, B: int):
    """``J(z, r, k, p, pc, d) -> (zdot, dzdot/dz)`` of the closed loop, mapped over ``B``."""
    import casadi as ca

    F = cl.field
    entry = _JACOBIANS.get(id(F))
    if entry is None or entry[0] is not F:
        z = ca.SX.sym("z", F.size1_in(0))
        ins = [z] + [ca.SX.sym(F.name_in(i), F.size1_in(i)) for i in range(1, F.n_in())]
        f = F(*ins)
        J = ca.Function("qc_tune_jac", ins, [f, ca.densify(ca.jacobian(f, z))])
        entry = _JACOBIANS[id(F)] = (F, J, {})
    maps = entry[2]
    if B not in maps:
        maps[B] = entry[1].map(B)
    return maps[B]


def rk4_ratio(model: QuadrotorModel, controller: Controller, scenario: Scenario,
              gains=None) -> np.ndarray:
    """The RK4 ratio of each gain set: its fastest pole against RK4's stability region.

    The rule is the module docstring's: the closed loop linearized at the
    scenario's equilibrium, ``rho = max |dt lambda| / r(arg(dt lambda))``
    over its poles, ``r`` the radius of RK4's stability region in that
    direction (2.785 on the negative real axis).  ``rho <= RK4_SAFETY``
    (0.9) is what :func:`tune` admits.

    Parameters
    ----------
    model : QuadrotorModel
    controller : Controller
        Its gains are the default.
    scenario : Scenario
        Gives ``dt``, the operating references (their final values) and the
        plant parameters.
    gains : array_like, shape (B, n_gains), optional
        Gain sets in ``controller.gains_type.names()`` order (default: the
        controller's).

    Returns
    -------
    numpy.ndarray
        Shape ``(B,)``.  ``inf`` where the Jacobian is not finite.

    Examples
    --------
    >>> import quadctl as qc
    >>> sc = qc.Scenario.tilt(15)
    >>> rho = qc.tuning.rk4_ratio(qc.QuadrotorModel(), qc.PID(), sc,
    ...                           [qc.PIDGains.preset("apso").to_vector()])
    >>> bool(rho[0] < qc.tuning.RK4_SAFETY)
    True
    """
    return _RK4Check(model, controller, scenario)(gains)


class _RK4Check:
    """:func:`rk4_ratio` with the per-scenario work (closed loop, operating point) done once."""

    def __init__(self, model, controller, scenario):
        from .simulation import closed_loop

        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        self.base = controller.gains.to_vector()
        self.dt = scenario.dt
        cl = self.cl = closed_loop(model, controller)
        r = cl.reference_inputs(scenario.t_final, scenario)[0]
        values = [n[len("ref_"):] for n in cl.reference_names if "_d" not in n[len("ref_"):]]
        r[len(values):] = 0.0  # an equilibrium: constant references
        params = scenario.params if scenario.params is not None else model.params
        from .simulation._args import believed_params

        p, pc = params.to_vector(), believed_params(model, controller).to_vector()
        d = np.zeros(cl.field.size1_in(5))
        try:
            z = cl.equilibrium(r, params=params)
        except ValueError:
            z = np.r_[np.asarray(model.hover_state(0.0, params=params), dtype=float),
                      np.zeros(cl.nc)]
            z[[model.state_names.index(c) for c in values]] = r[:len(values)]
        self.nz = cl.nx + cl.nc
        self.z, self.vectors = z, (r, p, pc, d)
        self.free = np.arange(len(STATE_NAMES), self.nz)

    def __call__(self, gains=None, h_lambda: bool = False):
        base, nz, free = self.base, self.nz, self.free
        G = np.atleast_2d(np.asarray(base if gains is None else gains, dtype=float))
        if G.ndim != 2 or G.shape[1] != base.size:
            raise ValueError(f"gains must have shape (B, {base.size}), got {G.shape}")
        B = G.shape[0]
        Z = np.tile(self.z, (B, 1))
        J = _jacobian(self.cl, B)
        R, P, PC, D = (np.tile(v, (B, 1)) for v in self.vectors)
        with np.errstate(all="ignore"):
            for it in range(8):
                # numpy buffers straight into the Function (column-major: a (B, n)
                # array is CasADi's (n, B)); not CasADi's argument conversion, whose
                # overload search swallows a Ctrl-C landing inside it and then
                # evaluates symbolically
                Fv, A = call_function(J, (Z, R, G, P, PC, D), ((B, nz), (B * nz, nz)))
                A = A.reshape(B, nz, nz).transpose(0, 2, 1)                         # (B, nz, nz)
                ok = np.isfinite(Fv).all(axis=1) & np.isfinite(A).all(axis=(1, 2))
                if not free.size or it == 7 or not ok.any() or \
                        np.abs(Fv[ok]).max(initial=0.0) < 1e-10:
                    break
                step = -np.einsum("bij,bj->bi", np.linalg.pinv(A[ok][:, :, free]), Fv[ok])
                Z[np.ix_(np.flatnonzero(ok), free)] += step
            finite = np.isfinite(A).all(axis=(1, 2))
            rho, hl = np.full(B, np.inf), np.full(B, np.inf)
            if finite.any():
                lam = np.linalg.eigvals(A[finite]) * self.dt
                zabs = np.abs(lam)
                theta = np.abs(np.angle(lam))
                rho[finite] = np.max(np.where(zabs > 0, zabs / _rk4_radius(theta), 0.0), axis=1)
                hl[finite] = zabs.max(axis=1)
        return (rho, hl) if h_lambda else rho


@dataclass(frozen=True, repr=False)
class TuningResult:
    """What :func:`tune` returns.

    Attributes
    ----------
    gains : Gains
        The best gains, as the controller's gains dataclass.
    controller : Controller
        The controller with those gains.
    cost : float
        Their cost (summed over the scenarios).
    optimizer_result : scipy.optimize.OptimizeResult
        The optimizer's result, with its ``history``.
    stepinfo : dict
        Channel -> :class:`~quadctl.stepresponse.StepInfo` of the tuned controller
        on the first scenario.
    space : GainSpace
        The tuned gains and their bounds.
    method : str
        The optimizer's name (``"pso"``, ``"apso"``, ``"de"`` or a
        callable's ``__name__``).
    wall_time : float
        Optimizer run time [s] (wall clock, without the final simulation
        and validation).
    n_simulations : int
        Closed-loop simulations asked for by the optimizer (candidates
        times scenarios; those rejected by the integrator check or stopped
        early count as well).  For an interrupted tuning, those completed
        before the interruption.
    scenarios : tuple of Scenario
        The scenarios the cost was summed over.
    validation : dict
        The best gains' cost on the first scenario at the tuning step ``dt``
        and at ``dt / 4`` (``"cost"``, ``"cost_fine"``, ``"dt_fine"``,
        ``"rel_diff"``): a large difference means the fixed step was too
        coarse for these gains (their fastest closed-loop pole is near the
        RK4 stability limit) and the optimizer exploited integration error.
        Empty when ``validate=False``, the tuned run diverged or the tuning
        was interrupted.
    interrupted : bool
        Whether the tuning was stopped by Ctrl-C (``KeyboardInterrupt``):
        then `gains` and `cost` are the best *so far* (the best candidate
        evaluated completely before the interruption), ``success`` is
        ``False`` and repr and table say "interrupted".
    response : SimulationResult or None
        The tuned controller's run on the first scenario (``stepinfo`` is
        its :meth:`~quadctl.simulation.SimulationResult.stepinfo`).
    integrator : dict
        The integrator check of the returned gains (module docstring):
        ``"check"`` (the mode), ``"rho"`` (largest RK4 ratio over the
        scenarios), ``"h_lambda"`` (largest ``dt |lambda|``), ``"valid"``
        (``rho <= RK4_SAFETY``).
    on_bounds : tuple of (str, str)
        Tuned gains that sit on a bound of the space (within 0.1 % of its
        width in the optimizer's coordinates), with ``"low"`` or ``"high"``:
        the box, not the cost, chose those values.  ``tune`` warns about
        them and repr and table say so.

    Examples
    --------
    >>> import quadctl as qc
    >>> res = qc.tune(qc.PID(), {"roll_kp": (1, 100), "roll_kd": (1, 50)},
    ...               qc.Scenario.tilt(15, t_final=1.0), method="pso", popsize=4, maxiter=2,
    ...               rng=1)
    >>> res.success, res.n_simulations, len(res.history.best)      # 4 particles x (2 + 1)
    (True, 12, 3)
    >>> type(res.gains).__name__, sorted(res.validation)
    ('PIDGains', ['cost', 'cost_fine', 'dt_fine', 'rel_diff'])
    >>> print(res.table())                                   # doctest: +ELLIPSIS
    | gain | value | bounds | on bound |
    | --- | --- | --- | --- |
    | roll_kp | ... | [1, 100] | ... |
    | roll_kd | ... | [1, 50] | ... |
    <BLANKLINE>
    Table: pso: cost ... after 12 simulations
    ...
    """

    gains: object
    controller: Controller
    cost: float
    optimizer_result: object
    stepinfo: dict
    space: GainSpace
    method: str
    wall_time: float
    n_simulations: int
    scenarios: tuple = field(default=())
    validation: dict = field(default_factory=dict)
    interrupted: bool = False
    response: object = None
    integrator: dict = field(default_factory=dict)
    on_bounds: tuple = ()

    @property
    def success(self) -> bool:
        """Whether the optimizer reported success (``True`` if it does not say;
        always ``False`` for an interrupted tuning)."""
        if self.interrupted:
            return False
        return bool(getattr(self.optimizer_result, "success", True))

    @property
    def history(self):
        """The optimizer's per-iteration history
        (:class:`~quadctl.optimize.result.OptimizeHistory` for the quadctl
        optimizers), or ``None`` if its result has none."""
        return getattr(self.optimizer_result, "history", None)

    def table(self) -> Table:
        """The tuned gains as a :class:`~quadctl.tables.Table`.

        Returns
        -------
        Table
            One row per tuned gain: value, bounds (``log`` marks a
            log-scale bound) and ``low``/``high`` when the gain sits on
            that bound (else ``-``); the caption gives the method and the cost, the
            notes the gains on bounds, the integrator check and the tuned
            response's largest overshoot.  ``print`` it for Markdown.
        """
        where = dict(self.on_bounds)
        rows = [[n, float(getattr(self.gains, n)),
                 f"[{lo:g}, {hi:g}]{' log' if s == 'log' else ''}", where.get(n, "-")]
                for n, (lo, hi, s) in self.space.bounds.items()]
        what = "INTERRUPTED, best so far: " if self.interrupted else ""
        notes = (["interrupted (Ctrl-C): the gains are the best found before the interruption, "
                  "not the result of the full run"] if self.interrupted else [])
        notes += self._notes()
        return Table(["gain", "value", "bounds", "on bound"], rows, fmt=[None, ".5g", None, None],
                     caption=f"{self.method}: {what}cost {self.cost:.6g} after "
                             f"{self.n_simulations} simulations", notes=notes)

    def _notes(self) -> list:
        out = []
        if self.on_bounds:
            out.append("on a bound (the box, not the cost, chose them): " + ", ".join(
                f"{n} = {getattr(self.gains, n):.4g} ({w})" for n, w in self.on_bounds))
        ig = self.integrator
        if ig and ig.get("check") != "off":
            out.append(f"integrator check: RK4 ratio {ig['rho']:.3g} "
                       f"({'inside' if ig['valid'] else 'OUTSIDE'} RK4's region, limit "
                       f"{RK4_SAFETY:g}; max dt|lambda| {ig['h_lambda']:.3g})")
        worst = self._worst_overshoot()
        if worst is not None:
            out.append(f"tuned response: largest overshoot {worst[1]:.3g} % ({worst[0]})")
        return out

    def _worst_overshoot(self):
        vals = [(c, float(s.Overshoot)) for c, s in (self.stepinfo or {}).items()
                if math.isfinite(float(s.Overshoot))]
        return max(vals, key=lambda v: v[1]) if vals else None

    def stepinfo_table(self) -> Table:
        """The tuned response's step characteristics, one row per channel.

        Returns
        -------
        Table
            Channel, overshoot [%], rise and settling time [s] and the
            steady-state error (signal units: rad or m) of :attr:`stepinfo`
            (the first scenario).
        """
        rows = [[c, float(s.Overshoot), float(s.RiseTime), float(s.SettlingTime),
                 float(s.SteadyStateError)] for c, s in (self.stepinfo or {}).items()]
        sc = self.scenarios[0].name if self.scenarios else "the first scenario"
        return Table(["channel", "overshoot [%]", "rise time [s]", "settling time [s]",
                      "steady-state error"], rows, fmt=[None, ".3g", ".3g", ".3g", ".2g"],
                     caption=f"{self.method}-tuned response on {sc}")

    def __repr__(self):
        msg = getattr(self.optimizer_result, "message", "")
        g = ", ".join(f"{n}={getattr(self.gains, n):.4g}" for n in self.space.names)
        what = "INTERRUPTED, best so far: " if self.interrupted else ""
        extra = ""
        if self.on_bounds:
            extra += "; ON BOUNDS: " + ", ".join(f"{n} ({w})" for n, w in self.on_bounds)
        worst = self._worst_overshoot()
        if worst is not None:
            extra += f"; overshoot up to {worst[1]:.3g} % ({worst[0]})"
        ig = self.integrator
        if ig and ig.get("check") != "off" and not ig.get("valid", True):
            extra += f"; OUTSIDE RK4's region (ratio {ig['rho']:.3g})"
        return (f"<TuningResult {self.method}: {what}cost {self.cost:.6g} after "
                f"{self.n_simulations} simulations in {self.wall_time:.2f} s ({msg}); {g}{extra}>")

    def _repr_html_(self):
        return "<pre>" + repr(self).replace("<", "&lt;").replace(">", "&gt;") + "</pre>"


def _method(method):
    from . import optimize

    if callable(method):
        return getattr(method, "__name__", "custom"), method
    table = {"pso": optimize.pso, "apso": optimize.apso, "de": optimize.differential_evolution}
    if method not in table:
        raise ValueError(f"method must be one of {sorted(table)} or a callable, got {method!r}")
    return method, table[method]


def tune(controller: Controller, space, scenarios=None, cost=None, method="apso", *,
         model: QuadrotorModel | None = None, popsize: int = 30, maxiter: int = 100, rng=None,
         workers: int | None = None, progress: bool = False, callback=None,
         validate: float | bool = 1e-3, integrator_check: str = "reject",
         early_stop: bool = True, **options) -> TuningResult:
    """Tune a controller's gains against scenarios and a cost.

    Parameters
    ----------
    controller : Controller
        Its current gains are the values of the gains not in ``space``.
    space : dict or GainSpace
        Gain name -> ``(low, high)`` or ``(low, high, "log")``.
    scenarios : Scenario or sequence of Scenario, optional
        The cost is summed over them (robust tuning over several masses:
        scenarios that differ in ``params``).  Default: the thesis's
        15-degree scenario.
    cost : str or Cost, optional
        ``"thesis"`` (eq 5.1 integrated), ``"tracking"`` (ISE of ``x, y,
        z``), ``"ise"``, ``"iae"``, ``"itae"``, ``"itse"`` or a
        :class:`~quadctl.costs.Cost`.  Default: each scenario's
        :attr:`~quadctl.scenarios.Scenario.default_cost` (eq 5.1 for an
        attitude or altitude scenario such as the default one, the tracking
        cost for a trajectory).
    method : {"apso", "pso", "de"} or callable
        Optimizer; a callable must accept ``(func, bounds, popsize=,
        maxiter=, rng=, callback=, vectorized=True, **options)``.
    model : QuadrotorModel, optional
        Default: ``QuadrotorModel()``.
    popsize, maxiter : int
        Swarm size and iterations.
    rng : int or numpy.random.Generator, optional
        Seed; the same seed gives the same result bit for bit.
    workers : int, optional
        Threads for the batch simulation (default: all cores).
    progress : bool
        Show a progress bar (tqdm if installed).
    callback : callable, optional
        ``callback(intermediate_result)``; raise ``StopIteration`` to stop.
    validate : float or bool
        Re-simulate the best gains at a four times finer step and warn when
        their cost changes by more than this relative tolerance (default 0.1 %;
        ``False`` skips it; see ``TuningResult.validation``).
    integrator_check : {"reject", "penalize", "off"}
        What happens to a candidate outside the fixed-step RK4's valid
        region (the rule of the module docstring: the closed loop's poles at
        the scenario's equilibrium, RK4 ratio above :data:`RK4_SAFETY`):
        ``"reject"`` (default) gives it the cost ``+inf``; ``"penalize"``
        multiplies its cost by ``(rho / RK4_SAFETY) ** 4``; ``"off"`` judges
        it by its simulated cost alone.
    early_stop : bool
        Stop a candidate's simulation once its running cost is above the
        cost it must beat (default ``True``).  Only optimizers that ask for
        it get it: ``"pso"`` and ``"apso"`` with ``variant="adaptive"``,
        whose updates only ask whether a particle beat its personal best
        (see :func:`quadctl.pso`, ``func.accepts_bound``); the returned
        gains, cost and history of bests are the same bit for bit as with
        ``early_stop=False``.  What changes: ``population_energies`` and
        ``history.mean`` see the stopped candidates' costs at the stop
        (lower bounds).  ``"de"``, ``"apso"`` with ``variant="thesis"`` or
        ``"linear"`` and user optimizers run every simulation to the end.
    **options
        Passed to the optimizer (e.g. ``w_min``, ``c1``).

    Returns
    -------
    TuningResult
        ``interrupted=True`` (best gains so far, no validation, and a
        ``RuntimeWarning``) if Ctrl-C stopped the optimizer after at least one
        candidate had a finite cost.  Code that goes on with the result (a
        study, a report) must check ``interrupted``.

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C before any candidate had a finite cost (nothing to return).
    TypeError, ValueError
        Bad arguments, before any simulation: the message names the argument
        and the value.

    Warns
    -----
    RuntimeWarning
        When tuned gains sit on a bound of the space (they are listed in
        ``TuningResult.on_bounds``: widen that bound, or accept that the box
        decided), when the returned gains fail the integrator check (only
        possible with ``"penalize"`` or ``"off"``), and as described for
        ``validate`` and interruptions.

    Notes
    -----
    A candidate whose cost is not finite (a diverged run, or a NaN from any
    source) counts as ``+inf``, so the optimizer never sees NaN.  The
    returned result carries the tuned response (``response``,
    ``stepinfo``; :meth:`TuningResult.stepinfo_table`): check the
    overshoot before flying the gains -- a cost such as eq 5.1 weights
    effort and error, not overshoot.

    Examples
    --------
    >>> import quadctl as qc
    >>> res = qc.tune(qc.PID(), {"roll_kp": (1, 100), "roll_kd": (1, 50)},
    ...               qc.Scenario.tilt(15, t_final=2.0), method="pso", popsize=6, maxiter=3,
    ...               rng=1)
    >>> sorted(res.stepinfo)
    ['phi', 'psi', 'theta', 'z']
    """
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a quadctl Controller, got {type(controller).__name__}")
    space = space if isinstance(space, GainSpace) else GainSpace(space)
    unknown = set(space.names) - set(controller.gains_type.names())
    if unknown:
        raise ValueError(f"space names unknown gains {sorted(unknown)}; "
                         f"{type(controller).__name__} has {list(controller.gains_type.names())}")
    if scenarios is None:
        scenarios = [Scenario.tilt(15.0)]
    elif isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    scenarios = list(scenarios)
    if not scenarios or not all(isinstance(s, Scenario) for s in scenarios):
        raise TypeError("scenarios must be a Scenario or a non-empty sequence of Scenario")
    popsize = _v.count(popsize, "popsize", minimum=2)
    maxiter = _v.count(maxiter, "maxiter", minimum=1)
    if workers is not None:
        workers = _v.count(workers, "workers", minimum=1)
    if not isinstance(progress, (bool, np.bool_)):
        raise TypeError(f"progress must be a bool, got {progress!r}")
    if not isinstance(early_stop, (bool, np.bool_)):
        raise TypeError(f"early_stop must be a bool, got {early_stop!r}")
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable or None, got {callback!r}")
    if not isinstance(validate, (bool, np.bool_)):
        validate = _v.nonnegative(validate, "validate")
    if model is not None and not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel or None, got {type(model).__name__}")
    _v.choice(integrator_check, "integrator_check", ("reject", "penalize", "off"))
    cost = None if cost is None else get_cost(cost)   # None: each scenario's default
    model = model or QuadrotorModel()
    mname, opt = _method(method)
    names = controller.gains_type.names()
    cols = [names.index(n) for n in space.names]
    base = controller.gains.to_vector()
    n_sims = [0]
    best = {"f": math.inf, "x": None}  # best complete evaluation so far (for Ctrl-C)
    checks = ([] if integrator_check == "off" else
              [_RK4Check(model, controller, sc) for sc in scenarios])

    def rho_of(G):
        return np.max([c(G) for c in checks], axis=0) if checks else np.zeros(len(G))

    def fitness(X, bound=None):
        X = np.atleast_2d(X)
        G = np.tile(base, (X.shape[0], 1))
        G[:, cols] = space.to_gains(X)
        rho = rho_of(G)
        bad = ~(rho <= RK4_SAFETY)
        total = np.zeros(X.shape[0])
        # rows whose cost is already decided need no simulation: rejected by
        # the integrator check, or (early stop) a partial sum above the bound
        run = ~bad if integrator_check == "reject" else np.ones(X.shape[0], dtype=bool)
        stop = None if bound is None or not early_stop else np.asarray(bound, dtype=float)
        for sc in scenarios:
            n_sims[0] += X.shape[0]
            if stop is not None:
                run &= ~(total > stop)
            if not run.any():
                continue
            rows = np.flatnonzero(run)
            r = evaluate_cost(model, controller, sc, gains=G[rows], cost=cost, workers=workers,
                              specialize=True, stop_above=None if stop is None else stop[rows])
            c = _v.finite_or_inf(r.cost)  # NaN or -inf is divergence, never a number
            c[np.asarray(r.diverged, dtype=bool)] = np.inf
            total[rows] += c
        if integrator_check == "reject":
            total[bad] = np.inf
        elif integrator_check == "penalize":
            total[bad] *= (rho[bad] / RK4_SAFETY) ** 4
        i = int(np.argmin(total))
        if total[i] < best["f"]:
            best["f"], best["x"] = float(total[i]), np.array(X[i], dtype=float)
        return total

    fitness.accepts_bound = True

    bar = Progress(f"tune {mname}", total=maxiter, enabled=progress)

    def cb(intermediate_result):
        bar.update(int(getattr(intermediate_result, "nit", 0)),
                   float(getattr(intermediate_result, "fun", np.nan)))
        if callback is not None:
            return callback(intermediate_result=intermediate_result)
        return None

    t0 = time.perf_counter()
    interrupted = False
    try:
        res = opt(fitness, space.optimizer_bounds(), popsize=popsize, maxiter=maxiter, rng=rng,
                  callback=cb, vectorized=True, **options)
    except KeyboardInterrupt:  # an optimizer that does not catch it itself
        interrupted, res = True, None
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    interrupted = interrupted or getattr(res, "status", None) == _STATUS_INTERRUPTED
    if interrupted:
        if best["x"] is None:
            raise KeyboardInterrupt(f"tune ({mname}) was interrupted before any candidate had a "
                                    f"finite cost ({n_sims[0]} simulations done): no gains to "
                                    "return")
        x, fun = best["x"], best["f"]
        warnings.warn(f"tune ({mname}) was interrupted (Ctrl-C) after {n_sims[0]} simulations: "
                      f"returning the best gains so far (cost {fun:.6g}); "
                      "TuningResult.interrupted is True", RuntimeWarning, stacklevel=2)
        if res is None:
            from scipy.optimize import OptimizeResult

            res = OptimizeResult(x=x.copy(), fun=fun, success=False, status=_STATUS_INTERRUPTED,
                                 message="interrupted", nfev=n_sims[0] // len(scenarios))
    else:
        x, fun = np.asarray(res.x, dtype=float), float(res.fun)
        if x.shape != (len(cols),) or not np.all(np.isfinite(x)):
            if best["x"] is None:
                raise RuntimeError(f"the optimizer {mname!r} returned x = {res.x!r} and no "
                                   "candidate had a finite cost")
            x, fun = best["x"], best["f"]
        if not math.isfinite(fun):
            fun = math.inf
            warnings.warn(f"tune ({mname}): no candidate had a finite cost (every run diverged); "
                          "the returned gains are not a tuning result: widen or move the bounds",
                          RuntimeWarning, stacklevel=2)
    gvec = base.copy()
    gvec[cols] = space.to_gains(x[None, :])[0]
    gains = controller.gains_type.from_vector(gvec)
    tuned = controller.with_gains(gains)
    r0 = simulate(model, tuned, scenarios[0], cost=cost, label=f"{mname} tuned")
    info = r0.stepinfo()
    checks = checks or [_RK4Check(model, controller, sc) for sc in scenarios]
    both = [c(gvec[None, :], h_lambda=True) for c in checks]
    rho, h_lam = (max(float(v[i][0]) for v in both) for i in (0, 1))
    integrator = {"check": integrator_check, "rho": rho, "h_lambda": h_lam,
                  "valid": bool(rho <= RK4_SAFETY)}
    if not integrator["valid"] and math.isfinite(fun):
        warnings.warn(f"tune ({mname}): the tuned gains lie outside RK4's valid region (RK4 "
                      f"ratio {rho:.3g} > {RK4_SAFETY:g}, dt |lambda| = {h_lam:.3g}): their cost "
                      "is integration error as much as control; use integrator_check='reject' "
                      "or a smaller dt", RuntimeWarning, stacklevel=2)
    lo_hi = np.array(space.optimizer_bounds())
    xb = space.from_gains(gvec[cols][None, :])[0]
    tol = 1e-3 * (lo_hi[:, 1] - lo_hi[:, 0])
    on_bounds = tuple((n, "low" if xb[j] - lo_hi[j, 0] <= tol[j] else "high")
                      for j, n in enumerate(space.names)
                      if xb[j] - lo_hi[j, 0] <= tol[j] or lo_hi[j, 1] - xb[j] <= tol[j])
    if on_bounds and math.isfinite(fun):
        warnings.warn(f"tune ({mname}): the optimum sits on the bounds of the space: " +
                      ", ".join(f"{n} = {getattr(gains, n):.4g} ({w} bound)" for n, w in on_bounds)
                      + "; the box, not the cost, chose these values: widen those bounds or "
                      "change the cost (see TuningResult.on_bounds)", RuntimeWarning, stacklevel=2)
    validation = {}
    if validate and not r0.diverged and not interrupted:
        fine = scenarios[0].replace(dt=scenarios[0].dt / 4)
        try:
            c_fine = float(evaluate_cost(model, tuned, fine, cost=cost, backend="vm").cost[0])
        except KeyboardInterrupt:   # the search is complete: keep its result, unvalidated
            interrupted = True
            warnings.warn(f"tune ({mname}) was interrupted (Ctrl-C) while validating the best "
                          "gains at dt/4: the search finished, the validation did not; "
                          "TuningResult.interrupted is True", RuntimeWarning, stacklevel=2)
        else:
            rel = abs(c_fine - r0.cost) / max(abs(c_fine), 1e-300)
            validation = {"cost": r0.cost, "cost_fine": c_fine, "dt_fine": fine.dt,
                          "rel_diff": rel}
            if not rel <= float(validate):
                warnings.warn(f"tune: the best gains' cost is {r0.cost:.6g} at dt = "
                              f"{scenarios[0].dt:g} but {c_fine:.6g} at dt/4 ({100 * rel:.2g} % "
                              "apart): the step is too coarse for these gains; narrow the "
                              "bounds of the fast (derivative) gains or use a smaller dt",
                              RuntimeWarning, stacklevel=2)
    return TuningResult(gains=gains, controller=tuned, cost=fun, optimizer_result=res,
                        stepinfo=info, space=space, method=mname, wall_time=wall,
                        n_simulations=n_sims[0], scenarios=tuple(scenarios),
                        validation=validation, interrupted=interrupted, response=r0,
                        integrator=integrator, on_bounds=on_bounds)
