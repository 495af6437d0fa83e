"""Robust tuning: gains tuned over a Monte-Carlo sample, not at one plant.

:func:`robust_objective` turns a sample of plants, initial states and
disturbances (a :class:`~quadctl.campaigns.MonteCarloResult`) into a
vectorized objective ``f(X) -> (n,)`` over candidate gains, in the
conventions of :mod:`quadctl.optimize`: each candidate is run on every
sample of the campaign (one compiled batch for the whole swarm) and its
costs are reduced to one number, the expected cost (``"mean"``), the worst
case (``"max"``) or a percentile (a number ``q`` in (0, 100)).
:func:`robust_tune` minimizes it with APSO, PSO or differential evolution.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .._validate import is_real
from ..optimize import apso, differential_evolution, pso
from ..optimize._common import STATUS_INTERRUPTED
from ..simulation import closed_loop
from . import _engine
from .monte_carlo import MonteCarloResult
from .workers import local_threads

__all__ = ["robust_objective", "robust_tune", "RobustTuning"]

_METHODS = {"apso": apso, "pso": pso, "de": differential_evolution}


def _reducer(objective):
    if callable(objective):
        return objective
    if objective == "mean":
        return lambda C: C.mean(axis=1)
    if objective == "max":
        return lambda C: C.max(axis=1)
    if is_real(objective) and 0.0 < float(objective) < 100.0:
        q = float(objective)

        def pct(C):
            with np.errstate(invalid="ignore"):
                v = np.percentile(C, q, axis=1)
            return np.where(np.isnan(v), math.inf, v)
        return pct
    raise ValueError(f"objective must be 'mean', 'max', a percentile in (0, 100) or a callable, "
                     f"got {objective!r}")


def robust_objective(sample: MonteCarloResult, space, *, objective="mean", workers=None):
    """The objective of a robust tuning: candidate gains -> one number over the sample.

    Parameters
    ----------
    sample : MonteCarloResult
        The plants, initial states and pulses to tune over (its model,
        controller, scenario and cost; its other gains stay as they were).
    space : GainSpace or dict
        The tuned gains and their bounds (:class:`quadctl.GainSpace`).
    objective : {"mean", "max"}, float or callable
        Expected cost, worst case, a percentile in (0, 100), or a callable
        ``(n_candidates, n_samples) costs -> (n_candidates,)``.  A diverged
        run costs ``inf``.
    workers : int, optional
        Threads of the compiled batch (default every core).

    Returns
    -------
    callable
        ``f(X) -> (n,)`` for ``X`` of shape ``(n, d)`` in the space's
        optimizer coordinates (vectorized, as :func:`quadctl.apso` takes it),
        with ``f.costs(X)``: the ``(n, n_samples)`` costs.

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.campaigns import Uniform, montecarlo, robust_objective
    >>> s = montecarlo(qc.QuadrotorModel(), qc.PID.preset("apso"), qc.Scenario.tilt(15, t_final=1.0),
    ...                n=3, rng=0, params={"mass": Uniform(0.55, 0.65)}, metrics=(), rotor=False)
    >>> f = robust_objective(s, {"altitude_kp": (50, 150)}, objective="max")
    >>> f([[97.8], [120.0]]).shape
    (2,)
    """
    from ..tuning import GainSpace

    if not isinstance(sample, MonteCarloResult) or not getattr(sample, "_context", None):
        raise TypeError(f"sample must be a MonteCarloResult of montecarlo(), got "
                        f"{type(sample).__name__}")
    space = space if isinstance(space, GainSpace) else GainSpace(dict(space))
    reduce = _reducer(objective)
    ctx = sample._context
    controller = ctx["controller"]
    names = controller.gains_type.names()
    unknown = [n for n in space.names if n not in names]
    if unknown:
        raise ValueError(f"space: unknown gain(s) {unknown}; gains are {names}")
    cols = [names.index(n) for n in space.names]
    model, scenario = ctx["model"], ctx["scenario"]
    cl = closed_loop(model, controller, scenario, ctx["cost"], ctx["backend"])
    # the sample's cost (the scenario's default if it named none); its channels, no
    # metrics, no rotor statistics: the same compiled loop as a campaign run with
    # metrics=(), rotor=False (only the cost is used)
    job = _engine.Job.make(model, controller, scenario, cl.cost, ctx.get("channels", ()), (),
                           False, 0.02, (0.1, 0.9), ctx["backend"])
    K0, P, X0, S = ctx["K"], ctx["P"], ctx["X0"], ctx["S"]
    n = len(P)
    threads = local_threads(workers) or 1

    def costs(X):
        G = space.to_gains(X)
        m = len(G)
        K = np.repeat(K0[:1], m * n, axis=0) if np.all(K0 == K0[0]) else np.tile(K0, (m, 1))
        K = K.copy()
        K[:, cols] = np.repeat(G, n, axis=0)
        out = _engine.run_chunk(job, K, np.tile(P, (m, 1)), np.tile(X0, (m, 1)),
                                np.tile(S, (m, 1)), threads)
        res = _engine.finish(out, job, cl.state_layout)
        return res["cost"].reshape(m, n)

    def f(X):
        return np.asarray(reduce(costs(X)), dtype=float)

    f.costs = costs
    return f


@dataclass(frozen=True, repr=False, eq=False)
class RobustTuning:
    """Result of :func:`robust_tune`.

    Attributes
    ----------
    gains : Gains
        The tuned gains (the controller's others unchanged).
    value : float
        The objective at :attr:`gains`.
    costs : numpy.ndarray
        The cost of :attr:`gains` on every sample, shape ``(n_samples,)``.
    initial_value : float
        The objective at the controller's own gains.
    initial_costs : numpy.ndarray
        Their costs on every sample.
    objective : str, float or callable
    result : OptimizeResult
        The optimizer's result (history included).
    interrupted : bool
        The search was stopped by Ctrl-C: :attr:`gains` are the best found
        before, not the result of the full search (the repr says so).
    feasible : bool
        Some candidate had a finite objective; ``False``: every one diverged
        on some sample, and :attr:`gains` are not a tuning result.
    """

    gains: object
    value: float
    costs: np.ndarray
    initial_value: float
    initial_costs: np.ndarray
    objective: object
    result: object
    interrupted: bool = False
    feasible: bool = True

    def __repr__(self):
        what = "INTERRUPTED (best so far), " if self.interrupted else ""
        what += "no feasible candidate, " if not self.feasible else ""
        return (f"<RobustTuning {what}objective {self.objective!r}: {self.initial_value:.4g} "
                f"-> {self.value:.4g} over {len(self.costs)} samples>")


def robust_tune(sample: MonteCarloResult, space, *, objective="mean", method="apso",
                popsize: int = 20, maxiter: int = 30, rng=None, workers=None,
                **options) -> RobustTuning:
    """Tune gains for a robust objective over a Monte-Carlo sample.

    Parameters
    ----------
    sample : MonteCarloResult
        The plants, initial states and pulses (and the model, controller,
        scenario and cost) to tune over.
    space : GainSpace or dict
        Tuned gains -> ``(low, high)`` or ``(low, high, "log")``.
    objective : {"mean", "max"}, float or callable
        As :func:`robust_objective`.
    method : {"apso", "pso", "de"} or callable
        Optimizer of :mod:`quadctl.optimize` (or one with its call shape).
    popsize, maxiter : int
        Swarm size and iterations.
    rng : int or numpy.random.Generator, optional
    workers : int, optional
        Threads of the compiled batch.
    **options
        Passed to the optimizer.

    Returns
    -------
    RobustTuning

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.campaigns import Uniform, montecarlo, robust_tune
    >>> s = montecarlo(qc.QuadrotorModel(), qc.PID.preset("apso"), qc.Scenario.tilt(15, t_final=1.0),
    ...                n=3, rng=0, params={"mass": Uniform(0.55, 0.65)}, metrics=(), rotor=False)
    >>> t = robust_tune(s, {"altitude_kp": (50, 150)}, objective="max", popsize=4, maxiter=2, rng=0)
    >>> bool(t.value <= t.initial_value or t.initial_value == float("inf"))
    True
    """
    f = robust_objective(sample, space, objective=objective, workers=workers)
    from ..tuning import GainSpace

    space = space if isinstance(space, GainSpace) else GainSpace(dict(space))
    opt = _METHODS.get(method, method) if isinstance(method, str) else method
    if not callable(opt):
        raise ValueError(f"method must be one of {sorted(_METHODS)} or a callable, "
                         f"got {method!r}")
    controller = sample._context["controller"]
    x_init = space.from_gains([[getattr(controller.gains, n) for n in space.names]])
    init_costs = f.costs(x_init)[0]
    try:
        res = opt(f, space.optimizer_bounds(), popsize=popsize, maxiter=maxiter, rng=rng,
                  vectorized=True, **options)
    except KeyboardInterrupt:
        raise KeyboardInterrupt("robust_tune was interrupted (Ctrl-C) inside an optimizer "
                                "that does not return what it found: no gains to return") \
            from None
    interrupted = getattr(res, "status", None) == STATUS_INTERRUPTED
    feasible = bool(np.isfinite(getattr(res, "fun", np.inf)))
    if interrupted:
        warnings.warn(f"robust_tune was interrupted (Ctrl-C) after {getattr(res, 'nit', 0)} "
                      "iterations: returning the best gains so far; RobustTuning.interrupted "
                      "is True", RuntimeWarning, stacklevel=2)
    elif not feasible:
        warnings.warn("robust_tune: no candidate had a finite objective (each diverged on "
                      "some sample): the returned gains are not a tuning result",
                      RuntimeWarning, stacklevel=2)
    g = space.to_gains(np.atleast_2d(res.x))[0]
    gains = controller.gains.replace(**{n: float(v) for n, v in zip(space.names, g)})
    best_costs = f.costs(np.atleast_2d(res.x))[0]
    red = _reducer(objective)
    return RobustTuning(gains=gains, value=float(red(best_costs[None, :])[0]), costs=best_costs,
                        initial_value=float(red(init_costs[None, :])[0]),
                        initial_costs=init_costs, objective=objective, result=res,
                        interrupted=interrupted, feasible=feasible)
