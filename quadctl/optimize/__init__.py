"""Derivative-free global optimizers with scipy.optimize conventions.

All three optimizers share one call shape, so the tuning interface can swap
them freely::

    res = method(func, bounds, popsize=30, maxiter=100, rng=0,
                 callback=None, vectorized=False, workers=1)

* :func:`pso` — standard particle swarm, thesis eqs 4.1-4.4.
* :func:`apso` — adaptive PSO, per-particle inertia of eq 4.5
  (:func:`apso_inertia`).  The default ``variant='adaptive'`` puts eq 4.5
  in a constriction band and adds elitist learning (it matches or beats
  pyswarms and pymoo on the standard test functions);
  ``variant='thesis'`` is the thesis's eq 4.5 verbatim; ``'linear'``
  narrows eq 4.5's band over the run.
* :func:`differential_evolution` — :func:`scipy.optimize.differential_evolution`
  behind the same call shape (total population `popsize`, ``(popsize, ndim)``
  vectorized orientation).

Conventions: ``func(x) -> float`` for ``x`` of shape ``(ndim,)``, or with
``vectorized=True`` ``func(X) -> (popsize,)`` for ``X`` of shape
``(popsize, ndim)`` (rows are points — the transpose of scipy's DE);
``bounds`` a sequence of ``(low, high)`` or :class:`scipy.optimize.Bounds`;
``rng`` a seed or :class:`numpy.random.Generator` (never global state);
``callback(intermediate_result)`` may raise ``StopIteration``; ``workers`` an
int (process pool) or a map-like callable.  Results are
:class:`OptimizeResult` (a :class:`scipy.optimize.OptimizeResult`) with an
:class:`OptimizeHistory`.  :func:`plot_convergence` compares runs.
"""

from ._de import differential_evolution
from ._plot import plot_convergence
from ._swarm import apso, apso_inertia, pso
from .result import OptimizeHistory, OptimizeResult

__all__ = [
    "pso",
    "apso",
    "apso_inertia",
    "differential_evolution",
    "plot_convergence",
    "OptimizeResult",
    "OptimizeHistory",
]
