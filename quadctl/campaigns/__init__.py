"""Which law works where: Monte-Carlo campaigns and regions of attraction.

* :func:`montecarlo` runs a control law over random samples of the plant's
  parameters, initial states, disturbances and gains, and returns per-sample
  outcomes with their statistics (:class:`MonteCarloResult`).
* :func:`region_of_attraction` sweeps initial tilts (and optionally other
  initial states) and reports from where each law recovers
  (:class:`RegionOfAttraction`: heat maps, the largest recoverable tilt per
  law in a :class:`~quadctl.Table`).

Both run every sample through one compiled closed loop that accumulates
the step-response characteristics (MATLAB ``stepinfo`` semantics) inside
the loop, so no trajectory is stored; both take ``workers``: local threads,
a map-like callable, an executor or a Dask ``distributed.Client``
(:mod:`quadctl.campaigns.workers`), with the same results bit for bit.

* :func:`robust_tune` tunes gains for the expected cost, the worst case or a
  percentile of the cost over a Monte-Carlo sample.

Submodules: ``monte_carlo``, ``roa``, ``robust``, ``workers``.

Examples
--------
>>> import quadctl as qc
>>> from quadctl.campaigns import montecarlo, Uniform
>>> mc = montecarlo(qc.QuadrotorModel(), qc.PID.preset("apso"),
...                 qc.Scenario.tilt(15, t_final=2.0), n=4,
...                 params={"mass": Uniform(0.55, 0.65)}, rng=0)
>>> mc.success_rate
1.0
"""

from .monte_carlo import METRICS, MonteCarloResult, Normal, Uniform, montecarlo, wilson_interval
from .roa import RegionOfAttraction, default_template, region_of_attraction
from .robust import RobustTuning, robust_objective, robust_tune

__all__ = ["montecarlo", "MonteCarloResult", "Uniform", "Normal", "wilson_interval", "METRICS",
           "region_of_attraction", "RegionOfAttraction", "default_template",
           "robust_tune", "robust_objective", "RobustTuning"]
