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
from .model import QuadrotorModel
from .optimize._common import STATUS_INTERRUPTED as _STATUS_INTERRUPTED
from .scenarios import Scenario
from .simulation import evaluate_cost, simulate
from .tables import Table

__all__ = ["tune", "TuningResult", "GainSpace"]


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
        Closed-loop simulations run by the optimizer (candidates times
        scenarios).  For an interrupted tuning, those completed before the
        interruption.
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
    | gain | value | bounds |
    | --- | --- | --- |
    | roll_kp | ... | [1, 100] |
    | roll_kd | ... | [1, 50] |
    <BLANKLINE>
    Table: pso: cost ... after 12 simulations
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
            One row per tuned gain: value and bounds (``log`` marks a
            log-scale bound); the caption gives the method and the cost.
            ``print`` it for Markdown.
        """
        rows = [[n, float(getattr(self.gains, n)), f"[{lo:g}, {hi:g}]{' log' if s == 'log' else ''}"]
                for n, (lo, hi, s) in self.space.bounds.items()]
        what = "INTERRUPTED, best so far: " if self.interrupted else ""
        notes = (["interrupted (Ctrl-C): the gains are the best found before the interruption, "
                  "not the result of the full run"] if self.interrupted else [])
        return Table(["gain", "value", "bounds"], rows, fmt=[None, ".5g", None],
                     caption=f"{self.method}: {what}cost {self.cost:.6g} after "
                             f"{self.n_simulations} simulations", notes=notes)

    def __repr__(self):
        msg = getattr(self.optimizer_result, "message", "")
        g = ", ".join(f"{n}={getattr(self.gains, n):.4g}" for n in self.space.names)
        what = "INTERRUPTED, best so far: " if self.interrupted else ""
        return (f"<TuningResult {self.method}: {what}cost {self.cost:.6g} after "
                f"{self.n_simulations} simulations in {self.wall_time:.2f} s ({msg}); {g}>")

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


def tune(controller: Controller, space, scenarios=None, cost="thesis", method="apso", *,
         model: QuadrotorModel | None = None, popsize: int = 30, maxiter: int = 100, rng=None,
         workers: int | None = None, progress: bool = False, callback=None,
         validate: float | bool = 1e-3, **options) -> TuningResult:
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
    cost : str or Cost
        ``"thesis"`` (eq 5.1 integrated), ``"ise"``, ``"iae"``, ``"itae"``,
        ``"itse"`` or a :class:`~quadctl.costs.Cost`.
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

    Notes
    -----
    A candidate whose cost is not finite (a diverged run, or a NaN from any
    source) counts as ``+inf``, so the optimizer never sees NaN.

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
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable or None, got {callback!r}")
    if not isinstance(validate, (bool, np.bool_)):
        validate = _v.nonnegative(validate, "validate")
    if model is not None and not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel or None, got {type(model).__name__}")
    cost = get_cost(cost)
    model = model or QuadrotorModel()
    mname, opt = _method(method)
    names = controller.gains_type.names()
    cols = [names.index(n) for n in space.names]
    base = controller.gains.to_vector()
    n_sims = [0]
    best = {"f": math.inf, "x": None}  # best complete evaluation so far (for Ctrl-C)

    def fitness(X):
        X = np.atleast_2d(X)
        G = np.tile(base, (X.shape[0], 1))
        G[:, cols] = space.to_gains(X)
        total = np.zeros(X.shape[0])
        for sc in scenarios:
            r = evaluate_cost(model, controller, sc, gains=G, cost=cost, workers=workers,
                              specialize=True)
            c = _v.finite_or_inf(r.cost)  # NaN or -inf is divergence, never a number
            c[np.asarray(r.diverged, dtype=bool)] = np.inf
            total += c
            n_sims[0] += X.shape[0]
        i = int(np.argmin(total))
        if total[i] < best["f"]:
            best["f"], best["x"] = float(total[i]), np.array(X[i], dtype=float)
        return total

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
    validation = {}
    if validate and not r0.diverged and not interrupted:
        fine = scenarios[0].replace(dt=scenarios[0].dt / 4)
        c_fine = float(evaluate_cost(model, tuned, fine, cost=cost, backend="vm").cost[0])
        rel = abs(c_fine - r0.cost) / max(abs(c_fine), 1e-300)
        validation = {"cost": r0.cost, "cost_fine": c_fine, "dt_fine": fine.dt, "rel_diff": rel}
        if not rel <= float(validate):
            warnings.warn(f"tune: the best gains' cost is {r0.cost:.6g} at dt = {scenarios[0].dt:g} "
                          f"but {c_fine:.6g} at dt/4 ({100 * rel:.2g} % apart): the step is too "
                          "coarse for these gains; narrow the bounds of the fast (derivative) "
                          "gains or use a smaller dt", RuntimeWarning, stacklevel=2)
    return TuningResult(gains=gains, controller=tuned, cost=fun, optimizer_result=res,
                        stepinfo=info, space=space, method=mname, wall_time=wall,
                        n_simulations=n_sims[0], scenarios=tuple(scenarios),
                        validation=validation, interrupted=interrupted)
