"""Particle swarm optimization (thesis eqs 4.1-4.4) and adaptive PSO (eq 4.5
and its variants), with scipy.optimize calling conventions.

Algorithm (both methods)
------------------------
1. Positions uniform in the bounds (``apso(variant='adaptive')``:
   log-uniform on coordinates whose positive bounds span three decades or
   more; ``x0``, if given, replaces particle 0);
   velocities start at zero (Engelbrecht 2012, "Particle swarm optimization:
   velocity initialization": zero initial velocity keeps the first move
   inside the box without harming search).
2. Evaluate the whole swarm (synchronous update, so evaluation can be
   parallel and the result does not depend on ``workers``); update each
   particle's best (eq 4.3) and the global best (eq 4.4).
3. Velocity (eq 4.1) ``v = w v + c1 r1 (pbest - x) + c2 r2 (gbest - x)``
   with ``r1, r2 ~ U(0, 1)`` drawn per particle *and* per dimension each
   iteration; then each component is clamped to ``[-vmax, vmax]``.
4. Position (eq 4.2) ``x = x + v``, followed by the boundary rule:

   * ``'absorb'`` (default): clip the position to the box and set the
     velocity component that crossed the wall to zero ("absorbing walls",
     Robinson & Rahmat-Samii 2004).  An optimum on the boundary stays
     reachable and a particle does not keep pushing into the wall.
   * ``'reflect'``: mirror the position at the wall and negate that velocity
     component (then clip, in case the step was longer than the box).

   Either way every evaluated point lies inside the bounds.
   ``apso(variant='adaptive')`` then moves a few particles to elitist
   learning points (see :func:`apso`) before the swarm is evaluated, so the
   batch size and ``nfev`` stay those of the other methods.
5. Repeat 2-4 ``maxiter`` times (``nfev = popsize * (maxiter + 1)``) unless
   the stagnation test, the callback or Ctrl-C stops it earlier.

The random stream is drawn in a fixed order from one ``numpy.random.Generator``
in the calling process, so the same ``rng`` seed gives a bit-identical result
(``x``, ``fun``, ``history``) for any ``workers`` and for ``vectorized``
True/False (provided ``func`` itself is deterministic).
"""

from __future__ import annotations

import numbers

import numpy as np

from . import _common as C
from .result import OptimizeResult

__all__ = ["pso", "apso", "apso_inertia"]

_BOUNDARY = ("absorb", "reflect")
_APSO_VARIANTS = ("adaptive", "thesis", "linear")
# per-variant defaults of (c1, c2, w_min, w_max)
_APSO_DEFAULTS = {
    "thesis": (2.0, 2.0, 0.3, 0.9),
    "linear": (2.0, 2.0, 0.3, 0.9),
    # Clerc & Kennedy (2002) constriction: chi = 0.7298, c = chi * 2.05
    "adaptive": (1.49618, 1.49618, 0.65, 0.7298),
}
# elitist learning of variant 'adaptive': share of the swarm relocated per
# iteration and the perturbation's standard deviation (fraction of the range)
_ELITIST_SHARE = 0.1
_ELITIST_SIGMA = (0.5, 0.05)
# log-uniform initial swarm of variant 'adaptive' on coordinates with bounds
# 0 < low and high >= _LOG_INIT_RATIO * low (three decades or more)
_LOG_INIT_RATIO = 1e3


# --------------------------------------------------------------------------
# eq 4.5
# --------------------------------------------------------------------------
def _half_ratio(num, den):
    """num / (2 den) with 0/0 -> 0.5 and x/inf -> 0 (including inf/inf)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = num / (2.0 * den)
    r = np.where(np.isposinf(den), 0.0, r)
    r = np.where((num == 0.0) & (den == 0.0), 0.5, r)
    return r


def apso_inertia(f_current, f_pbest, f_gbest, w_min=0.3, w_max=0.9):
    """Per-particle inertia weight of the thesis's adaptive PSO (eq 4.5).

    .. math::

        \\alpha_{1,i} = \\frac{F_{pbest,i}}{2 F_{p,i}}, \\qquad
        \\alpha_{2,i} = \\frac{F_{gbest}}{2 F_{pbest,i}}, \\qquad
        w_i = w_{max} - (w_{max} - w_{min})(\\alpha_{1,i} + \\alpha_{2,i})

    For costs with ``0 <= f_gbest <= f_pbest <= f_current`` (always true
    inside :func:`apso`) each alpha lies in [0, 0.5] and ``w`` in
    ``[w_min, w_max]``: a particle at the global best gets ``w_min`` (local
    search), a particle far worse than its own and the swarm's best gets
    nearly ``w_max`` (global search).

    Eq 4.5 assumes positive costs.  The rules for other values are:

    * **NaN** is treated as ``+inf`` (the worst cost), as in the optimizers.
    * **Negative costs**: if the smallest of all the given costs ``m`` is
      negative, every cost is shifted by it, ``F' = F - m``, so the best
      becomes 0 and the ratios measure the distance above the swarm's best.
      Costs that are already ``>= 0`` are used unshifted (eq 4.5 verbatim).
      If ``m = -inf`` the costs equal to ``-inf`` become 0 and all others
      ``+inf``.
    * **Zero**: ``0/0`` (a particle whose best and current cost are both the
      optimum) counts as a fully successful ratio, ``alpha = 0.5``; ``0/x``
      for ``x > 0`` is 0 as usual.
    * **Infinity**: a ratio with an infinite denominator is 0, including
      ``inf/inf`` (a particle that never found a finite cost is
      "unsuccessful" and explores with a large weight).

    Parameters
    ----------
    f_current : array_like, shape (n,)
        Cost of each particle's current position, :math:`F_{p,i}`.
    f_pbest : array_like, shape (n,)
        Cost of each particle's best position so far (eq 4.3, already
        updated with the current cost), :math:`F_{pbest,i}`.
    f_gbest : float
        The swarm's best cost (eq 4.4), :math:`F_{gbest}`.
    w_min, w_max : float, optional
        Bounds of the inertia weight; the thesis uses 0.3 and 0.9.

    Returns
    -------
    w : ndarray, shape (n,)
        The inertia weight of each particle.

    Examples
    --------
    >>> apso_inertia([4.0, 2.0], [2.0, 2.0], 1.0)  # alphas .25+.25, .5+.25
    array([0.6 , 0.45])
    >>> apso_inertia([0.0], [0.0], 0.0)             # 0/0 -> 0.5: w = w_min
    array([0.3])
    """
    w_min = C.check_real("w_min", w_min)
    w_max = C.check_real("w_max", w_max)
    if w_min > w_max:
        raise ValueError(f"w_min must be <= w_max, got w_min={w_min}, "
                         f"w_max={w_max}")
    return _apso_inertia(f_current, f_pbest, f_gbest, w_min, w_max)


def _apso_inertia(f_current, f_pbest, f_gbest, w_min, w_max):
    fc = np.atleast_1d(np.asarray(f_current, dtype=float)).copy()
    fp = np.atleast_1d(np.asarray(f_pbest, dtype=float)).copy()
    fg = np.asarray(f_gbest, dtype=float).copy()
    if fc.shape != fp.shape:
        raise ValueError(f"f_current and f_pbest must have the same shape, "
                         f"got {fc.shape} and {fp.shape}")
    for a in (fc, fp, fg):
        a[np.isnan(a)] = np.inf
    m = min(float(fc.min()), float(fp.min()), float(fg.min()))
    if m < 0:
        with np.errstate(invalid="ignore"):  # -inf - -inf, masked by where
            fc, fp, fg = (np.where(a == m, 0.0, a - m) for a in (fc, fp, fg))
    a1 = _half_ratio(fp, fc)
    a2 = _half_ratio(fg, fp)
    return w_max - (w_max - w_min) * (a1 + a2)


# --------------------------------------------------------------------------
# the shared loop
# --------------------------------------------------------------------------
def _check_vmax(vmax, lo, hi):
    if vmax is None:
        return 0.2 * (hi - lo)
    try:
        v = np.broadcast_to(np.asarray(vmax, dtype=float), lo.shape).copy()
    except (TypeError, ValueError) as e:
        raise ValueError(f"vmax must be a positive float or an array of "
                         f"shape {lo.shape}, got {vmax!r}") from e
    if np.any(np.isnan(v)) or np.any(v <= 0):
        raise ValueError(f"vmax must be > 0 (np.inf disables clamping), "
                         f"got {vmax!r}")
    return v


def _check_common(func, bounds, popsize, maxiter, c1, c2, rng, callback,
                  x0, ftol, patience, boundary):
    C.check_func(func)
    lo, hi = C.check_bounds(bounds)
    popsize = C.check_int("popsize", popsize, 2)
    maxiter = C.check_int("maxiter", maxiter, 1)
    c1 = C.check_real("c1", c1, minimum=0.0)
    c2 = C.check_real("c2", c2, minimum=0.0)
    gen = C.check_rng(rng)
    C.check_callback(callback)
    x0 = C.check_x0(x0, lo, hi)
    ftol, patience = C.check_stopping(ftol, patience)
    if boundary not in _BOUNDARY:
        raise ValueError(f"boundary must be one of {_BOUNDARY}, got "
                         f"{boundary!r}")
    return lo, hi, popsize, maxiter, c1, c2, gen, x0, ftol, patience


def _log_decades(lo, hi):
    """Coordinates that ``apso(variant='adaptive')`` initializes log-uniformly:
    positive bounds spanning at least three decades."""
    return (lo > 0) & (hi >= _LOG_INIT_RATIO * lo)


def _run_swarm(method, func, lo, hi, popsize, maxiter, c1, c2, inertia,
               vmax, boundary, gen, callback, workers, vectorized, x0, ftol,
               patience, disp, progress, per_particle, relocate=None, bounded=False,
               uninformed_pbest=False, log_init=None):
    n, d = popsize, lo.size
    span = hi - lo
    diag = float(np.linalg.norm(span))
    mapper = C.Mapper(workers, func, vectorized)
    ev = C.Evaluator(func, d, vectorized, mapper)
    rec = C.Recorder(diag, with_inertia=True)
    nan_w = np.full(n, np.nan) if per_particle else np.nan
    bar = None

    X = lo + gen.random((n, d)) * span
    if log_init is not None and log_init.any():
        # the same uniform draws, mapped to log-uniform: log x uniform in
        # [log lo, log hi] on these coordinates
        j = log_init
        X[:, j] = np.clip(np.exp(np.log(lo[j]) + (X[:, j] - lo[j]) / span[j]
                                 * np.log(hi[j] / lo[j])), lo[j], hi[j])
    if x0 is not None:
        X[0] = x0
    V = np.zeros((n, d))
    f = np.full(n, np.inf)
    pbest, pbest_f = X.copy(), f.copy()
    g = 0
    nit = 0
    status, message = C.STATUS_MAXITER, "maximum number of iterations reached"
    interrupted_cleanly = True
    try:
        bar = C.Progress(progress, maxiter, method, disp)
        f = ev(X)
        pbest_f = f.copy()
        g = int(np.argmin(pbest_f))
        rec.add(pbest_f[g], f, X, ev.nfev, nan_w)
        for k in range(1, maxiter + 1):
            w = inertia(k, f, pbest_f, pbest_f[g])
            r1 = gen.random((n, d))
            r2 = gen.random((n, d))
            wcol = w[:, None] if np.ndim(w) else w
            P = pbest
            if uninformed_pbest and not np.isfinite(pbest_f).all():
                # a personal best with an infinite cost carries no information:
                # such a particle follows the swarm's best alone
                P = np.where(np.isfinite(pbest_f)[:, None], pbest, pbest[g])
            Vn = (wcol * V + c1 * r1 * (P - X)
                  + c2 * r2 * (pbest[g] - X))
            np.clip(Vn, -vmax, vmax, out=Vn)
            Xn = X + Vn
            if boundary == "absorb":
                out = (Xn < lo) | (Xn > hi)
                Xn = np.clip(Xn, lo, hi)
                Vn[out] = 0.0
            else:  # reflect
                below, above = Xn < lo, Xn > hi
                Xn = np.where(below, 2 * lo - Xn, Xn)
                Xn = np.where(above, 2 * hi - Xn, Xn)
                Vn[below | above] *= -1.0
                Xn = np.clip(Xn, lo, hi)
            if relocate is not None:
                relocate(k, Xn, Vn, pbest, pbest_f, g)
            # a bound-accepting func may return any value above pbest_f for a
            # point that does not improve on it: the update below only asks
            # "f < pbest_f?" (and, with bounded=True, nothing else of f)
            fn = ev(Xn, bound=pbest_f if bounded else None)
            # commit the iteration only once its evaluation is complete
            X, V, f = Xn, Vn, fn
            better = f < pbest_f
            pbest[better] = X[better]
            pbest_f[better] = f[better]
            g = int(np.argmin(pbest_f))
            nit = k
            rec.add(pbest_f[g], f, X, ev.nfev, w)
            bar.update(k, pbest_f[g], rec.mean[-1], rec.div[-1])
            inter = OptimizeResult(
                x=pbest[g].copy(), fun=float(pbest_f[g]), nit=k,
                nfev=ev.nfev, population=X.copy(),
                population_energies=f.copy(), inertia=np.copy(w),
                diversity=rec.div[-1])
            if C.call_callback(callback, inter):
                status = C.STATUS_CALLBACK
                message = (f"stopped by the callback (StopIteration) at "
                           f"iteration {k}")
                break
            if C.stagnated(rec.best, ftol, patience):
                status = C.STATUS_STAGNATION
                message = C.stagnation_message(ftol, patience)
                break
    except KeyboardInterrupt:
        interrupted_cleanly = False
        status, message = C.STATUS_INTERRUPTED, "interrupted"
    finally:
        if bar is not None:
            bar.close()
        mapper.close(cancel=not interrupted_cleanly)

    if not rec.best:  # interrupted during the initial evaluation
        x_best = (np.full(d, np.nan) if ev.best_x is None else ev.best_x)
        fun = ev.best_f
    else:
        x_best, fun = pbest[g].copy(), float(pbest_f[g])
    kw = dict(x=x_best, fun=fun, nit=nit, method=method,
              history=rec.history(), population=X.copy(),
              population_energies=f.copy(), pbest=pbest.copy(),
              pbest_energies=pbest_f.copy())
    return C.finish(kw, ev, status, message)


# --------------------------------------------------------------------------
# public functions
# --------------------------------------------------------------------------
def _check_w(w):
    if isinstance(w, (tuple, list, np.ndarray)):
        if len(w) != 2:
            raise ValueError(f"w must be a float or a (w_start, w_end) pair, "
                             f"got {w!r}")
        ws = C.check_real("w_start", w[0], minimum=0.0)
        we = C.check_real("w_end", w[1], minimum=0.0)
        return ws, we
    if isinstance(w, numbers.Real) and not isinstance(w, bool):
        w = C.check_real("w", w, minimum=0.0)
        return w, w
    raise TypeError(f"w must be a float or a (w_start, w_end) pair, got "
                    f"{type(w).__name__}: {w!r}")


def pso(func, bounds, *, popsize=30, maxiter=100, c1=2.0, c2=2.0,
        w=(0.9, 0.4), vmax=None, boundary="absorb", rng=None, callback=None,
        workers=1, vectorized=False, x0=None, ftol=0.0, patience=None,
        disp=False, progress=None):
    """Minimize a function with the standard particle swarm (eqs 4.1-4.4).

    Parameters
    ----------
    func : callable
        ``func(x) -> float`` with ``x`` of shape ``(ndim,)``; or, with
        ``vectorized=True``, ``func(X) -> ndarray (popsize,)`` with ``X`` of
        shape ``(popsize, ndim)`` (one particle per **row**; note scipy's DE
        uses the transpose, ``(ndim, S)``).  ``func`` receives a copy, so it
        may keep or modify it.  A NaN cost is treated as ``+inf`` (worst) and
        counted in ``n_nonfinite``.
    bounds : sequence of (low, high) or scipy.optimize.Bounds
        Finite box, ``low <= high`` in every dimension.  Particles never
        leave it.
    popsize : int, optional
        Number of particles (>= 2).  Default 30.
    maxiter : int, optional
        Number of swarm updates after the initial evaluation (>= 1);
        ``nfev = popsize * (maxiter + 1)``.  Default 100.
    c1, c2 : float, optional
        Cognitive and social acceleration coefficients (>= 0); default 2, as
        in the thesis (section 4.1.3).
    w : float or (float, float), optional
        Inertia weight: a constant, or a ``(w_start, w_end)`` pair decreased
        linearly over the iterations.  Default ``(0.9, 0.4)``: with the
        thesis's ``c1 = c2 = 2`` a constant weight either diverges (the
        thesis's w = 1 relies entirely on `vmax`) or, at 0.7298, sits outside
        the swarm's stability region (0.7298 is Clerc's constriction factor,
        meant for ``c1 = c2 = 1.49618``); the linearly decreasing 0.9 -> 0.4
        schedule is the setting Shi & Eberhart (1998, 1999) tuned for
        ``c = 2`` with velocity clamping, and it is what "standard PSO" meant
        when the thesis's references were written.  For Clerc's setting
        (better on the standard benchmarks, see
        ``benchmarks/bench_optimizers.py``) pass ``w=0.7298, c1=1.49618,
        c2=1.49618``; for the thesis's own standard PSO (section 5.1) pass
        ``w=1.0``.
    vmax : float or array_like, optional
        Per-dimension velocity clamp; default ``0.2 * (high - low)`` (the
        common 10-20 % of the range; pymoo's default too).  ``np.inf``
        disables clamping.
    boundary : {'absorb', 'reflect'}, optional
        What happens when a move crosses the box: ``'absorb'`` clips the
        position and zeroes that velocity component; ``'reflect'`` mirrors
        the position and negates that component.
    rng : None, int, SeedSequence or numpy.random.Generator, optional
        Source of randomness; never numpy's global state.  The same seed
        gives a bit-identical result, history included.
    callback : callable, optional
        ``callback(intermediate_result)`` called after every iteration with an
        `OptimizeResult` holding ``x, fun, nit, nfev, population,
        population_energies, inertia, diversity``.  Raising ``StopIteration``
        stops the run (``success=False``, ``status=2``).
    workers : int or map-like callable, optional
        ``1`` evaluates serially; an int ``> 1`` (or ``-1`` for all cores)
        uses a process pool of that size, which needs a picklable ``func``
        (a module-level function or a ``functools.partial``); any callable
        ``workers(func, iterable)`` is used as the map (e.g.
        ``multiprocessing.Pool.map``, ``ThreadPoolExecutor(n).map`` —
        threads suit numpy/CasADi costs that release the GIL — or a Dask
        ``client.map``; Future-like results are resolved with
        ``.result()``).  With ``vectorized=True`` an int splits the swarm into
        that many row blocks, one ``func`` call each.  The result does not
        depend on `workers`.
    vectorized : bool, optional
        Whether `func` takes the whole swarm ``(popsize, ndim)`` at once.  A
        return value of the wrong shape raises ``ValueError``.  A vectorized
        ``func`` with the attribute ``accepts_bound = True`` is called as
        ``func(X, bound=b)`` after the initial evaluation (one call per
        iteration, ``workers=1``), ``b`` of shape ``(popsize,)`` the
        particles' personal-best costs: for a row whose cost is above
        ``b[i]`` it may return any value above ``b[i]`` instead (e.g. the
        cost of a simulation stopped once its running cost passed
        ``b[i]``).  The swarm's update only asks "below ``b[i]``?", so the
        result (``x, fun``, personal bests, ``history.best``) is the same
        bit for bit; ``population_energies`` and ``history.mean`` then hold
        the returned values.  :func:`apso` passes the bound with
        ``variant='adaptive'`` only (eq 4.5 as printed needs every cost).
    x0 : array_like, optional
        A point inside the bounds that replaces the first random particle.
    ftol, patience : float, int, optional
        Stagnation stop: if `patience` is given, stop (``success=True``,
        ``status=1``) once ``best[k - patience] - best[k] <=
        ftol * |best[k - patience]|``.  Default: no stagnation stop.
    disp : bool, optional
        Print one line per iteration.
    progress : None, bool or tqdm-like class, optional
        ``True`` shows a ``tqdm`` bar; a class is called as
        ``progress(total=maxiter, desc=method)``.

    Returns
    -------
    OptimizeResult
        ``x, fun, nit, nfev, success, status, message, history,
        population, population_energies, pbest, pbest_energies,
        n_nonfinite``.  Ctrl-C during the run returns the best point found so
        far with ``success=False`` and ``message='interrupted'``.

    Raises
    ------
    ValueError, TypeError
        For invalid arguments (naming the argument and its value) before any
        evaluation; ``ValueError`` for a vectorized return of the wrong shape.

    See Also
    --------
    apso : adaptive PSO (eq 4.5 and its variants).
    differential_evolution : scipy's DE with the same call shape.

    Examples
    --------
    >>> import numpy as np
    >>> res = pso(lambda x: float(np.sum(x**2)), [(-5, 5)] * 3, rng=1)
    >>> bool(res.fun < 1e-6), res.nit, res.nfev
    (True, 100, 3030)
    """
    (lo, hi, popsize, maxiter, c1, c2, gen, x0, ftol,
     patience) = _check_common(func, bounds, popsize, maxiter, c1, c2, rng,
                               callback, x0, ftol, patience, boundary)
    ws, we = _check_w(w)
    vmax = _check_vmax(vmax, lo, hi)

    def inertia(k, f, pbest_f, gbest_f):
        if maxiter == 1:
            return ws
        return ws + (we - ws) * (k - 1) / (maxiter - 1)

    return _run_swarm("pso", func, lo, hi, popsize, maxiter, c1, c2,
                      inertia, vmax, boundary, gen, callback, workers,
                      vectorized, x0, ftol, patience, disp, progress,
                      per_particle=False, bounded=True)


def _elitist_relocation(n, lo, hi, maxiter, gen):
    """The elitist-learning move of ``apso(variant='adaptive')``.

    Returns ``relocate(k, X, V, pbest, pbest_f, g)``, which overwrites, in
    place, the position and velocity of the ``ceil(share * n)`` particles with
    the worst personal best by a copy of the global best with one random
    coordinate perturbed (clipped to the bounds), and zero velocity.
    """
    m = max(1, int(np.ceil(_ELITIST_SHARE * n)))
    m = min(m, n - 1)  # never the global best itself (n >= 2)
    span = hi - lo
    d = lo.size
    s_start, s_end = _ELITIST_SIGMA

    def relocate(k, X, V, pbest, pbest_f, g):
        t = 0.0 if maxiter == 1 else (k - 1) / (maxiter - 1)
        sigma = s_start + (s_end - s_start) * t
        worst = np.argsort(pbest_f, kind="stable")[n - m:]
        dims = gen.integers(0, d, size=m)
        z = gen.standard_normal(m)
        rows = np.arange(m)
        Xw = np.repeat(pbest[g][None, :], m, axis=0)
        Xw[rows, dims] = np.clip(Xw[rows, dims] + sigma * span[dims] * z,
                                 lo[dims], hi[dims])
        X[worst] = Xw
        V[worst] = 0.0

    return relocate


def apso(func, bounds, *, popsize=30, maxiter=100, c1=None, c2=None,
         w_min=None, w_max=None, variant="adaptive", vmax=None,
         boundary="absorb", rng=None, callback=None, workers=1,
         vectorized=False, x0=None, ftol=0.0, patience=None, disp=False,
         progress=None):
    """Minimize a function with adaptive PSO: eq 4.5's per-particle inertia.

    Each particle gets its own inertia weight every iteration from
    :func:`apso_inertia` (eq 4.5): near `w_min` when its current cost is
    close to its own best and to the swarm's best (local search), near
    `w_max` when it is far worse (global search).  Everything else (eqs
    4.1-4.4, velocity clamp, boundary rule, evaluation) is as in
    :func:`pso`.  Three variants:

    ``'adaptive'`` (default)
        Eq 4.5 inside Clerc & Kennedy's (2002) constriction, plus the
        elitist learning of Zhan et al. (2009, "Adaptive particle swarm
        optimization", IEEE Trans. SMC-B 39(6)):

        * acceleration ``c1 = c2 = 1.49618`` and eq 4.5's band
          ``[w_min, w_max] = [0.65, 0.7298]``, i.e. Clerc's constriction
          factor ``chi = 0.7298`` is the upper limit and a particle at the
          global best slows to 0.65.
        * eq 4.5's first ratio from success alone: ``alpha_1 = 1/2`` for a
          particle whose last move improved its personal best (eq 4.5's
          value there: ``F_pbest = F_p``), ``alpha_1 = 0`` for any other
          (eq 4.5's limit of a far worse move); ``alpha_2 =
          F_gbest / (2 F_pbest)`` as printed.  So the update asks of a
          particle's cost only whether it beat its personal best, which
          lets a cost that is expensive to evaluate stop early (``func``
          with ``accepts_bound``, see :func:`pso`; :func:`quadctl.tune`
          stops simulations this way), with the same result bit for bit.
        * a particle whose personal best cost is ``+inf`` (it has met only
          diverged or rejected points: :func:`quadctl.tune` rejects gains
          outside the integrator's valid region, most of a wide initial
          box) takes the global best as its cognitive attractor too: its
          "personal best" is just its first position, which carries no
          information.  Costs that are always finite (the test functions
          below) are not affected.  Every weight of that band satisfies
          Poli's (2009) second-order stability condition of the velocity
          recursion, ``c1 + c2 < 24 (1 - w^2) / (7 - 5 w)``; with the
          thesis's ``c1 = c2 = 2`` it holds only for ``1/3 < w < 1/2``, so
          most of eq 4.5's band [0.3, 0.9] relies on the velocity clamp.
        * log-uniform initial swarm: on every coordinate whose bounds are
          positive and span at least three decades (``0 < l_j`` and
          ``u_j >= 1000 l_j``) the initial positions are drawn with
          ``ln x_ij ~ U(ln l_j, ln u_j)`` instead of uniformly (the moves
          stay linear).  A uniform draw puts 90 % of the particles in the
          top decade of such a box and almost none below a tenth of it;
          the log-uniform draw gives each decade the same share, the usual
          prior for a scale parameter such as a gain (Bergstra & Bengio
          2012, "Random search for hyper-parameter optimization", JMLR 13).
          Bounds that contain 0 or span less than three decades, such as
          those of the test functions below, are not affected.
        * elitist learning: each iteration, before the swarm is evaluated,
          the ``m = ceil(popsize / 10)`` particles with the worst personal
          best are moved to a copy of the global best with **one** random
          coordinate ``j`` perturbed,

          .. math::

             x_{i,j} = \\mathrm{clip}\\big(x_{gbest,j} + \\sigma_k
                       (u_j - l_j)\\, \\mathcal{N}(0, 1),\\ l_j,\\ u_j\\big),
             \\qquad V_i = 0,

             \\sigma_k = \\sigma_0 + (\\sigma_1 - \\sigma_0)
                        \\frac{k - 1}{K - 1},\\quad \\sigma_0 = 0.5,\\
                        \\sigma_1 = 0.05,

          with ``K = maxiter`` and ``[l, u]`` the bounds.  A point better than
          the global best becomes the new global best through eqs 4.3-4.4;
          otherwise it replaces one of the swarm's worst particles.  This is
          Zhan's elitist learning strategy without its state estimation (it
          runs every iteration), and what lets the swarm leave the local
          minima of multimodal costs such as Rastrigin's.  The moved
          particles are evaluated in the same batch, so ``nfev = popsize *
          (nit + 1)`` as for the other variants.

        Measured (``benchmarks/bench_optimizers.py``: 10-D, 30 particles x
        200 iterations, median of 10 seeds) it matches or beats the best of
        pyswarms ``GlobalBestPSO`` (documented and Clerc settings) and
        pymoo's adaptive PSO on sphere, Rosenbrock, Rastrigin and Ackley:

        =============  ==========  ==========  =========  =========
        median         sphere      Rosenbrock  Rastrigin  Ackley
        =============  ==========  ==========  =========  =========
        'adaptive'     1.0e-12     3.82        0.52       6.9e-6
        best external  2.0e-9      5.45        6.07       4.1e-4
        'thesis'       4.8e-6      5.65        7.46       2.6e-5
        =============  ==========  ==========  =========  =========

        On the PID tuning of ``benchmarks/bench_tuning.py`` (12 gains in
        (0.01, 100), 30 particles x 100 iterations, eq 5.1) the median cost
        over seeds 0-19 is 0.03112 against 0.03176 for :func:`pso`
        (0.03175 with a uniform initial swarm); it is lower than
        :func:`pso`'s in 11 of the 20 seeds.

    ``'thesis'``
        Eq 4.5 verbatim with the thesis's settings (``c1 = c2 = 2``,
        ``w_i`` in ``[0.3, 0.9]`` throughout the run).  The thesis
        reproduction uses it.  Near the optimum a particle's ratios
        ``F_pbest/F_p`` become tiny, so eq 4.5 drives almost every weight to
        `w_max` and the swarm cannot refine.
    ``'linear'``
        Eq 4.5 with its upper limit decreased linearly over the run,
        ``w_max(k) = w_min + (w_max - w_min) (maxiter - k) / (maxiter - 1)``,
        so the band narrows to `w_min` at the last iteration: eq 4.5 inside
        Shi & Eberhart's (1999) linearly decreasing inertia (thesis
        settings otherwise).

    Parameters
    ----------
    func, bounds, popsize, maxiter, vmax, boundary, rng, callback, workers, \
vectorized, x0, ftol, patience, disp, progress
        As in :func:`pso`.
    c1, c2 : float, optional
        Acceleration coefficients (>= 0).  Default: the variant's, 1.49618
        for ``'adaptive'``, 2 for ``'thesis'`` and ``'linear'`` (thesis,
        section 5.1).
    w_min, w_max : float, optional
        Range of the adaptive inertia weight.  Default: the variant's,
        ``[0.65, 0.7298]`` for ``'adaptive'``, ``[0.3, 0.9]`` (thesis) for
        ``'thesis'`` and ``'linear'``.
    variant : {'adaptive', 'thesis', 'linear'}, optional
        See above; default ``'adaptive'``.

    Returns
    -------
    OptimizeResult
        As for :func:`pso`; ``history.inertia`` has shape
        ``(nit + 1, popsize)`` (row 0 is NaN; with ``'adaptive'`` the
        entries of the particles moved by elitist learning are the eq 4.5
        weights they were not given).  The same `rng` gives the same
        result bit for bit, for any `workers` and `vectorized`.

    See Also
    --------
    apso_inertia : the eq 4.5 weight and its rules for zero, negative, NaN
        and infinite costs.
    pso : the standard particle swarm.

    Examples
    --------
    >>> import numpy as np
    >>> from quadctl.optimize.functions import rastrigin
    >>> res = apso(rastrigin, [(-5.12, 5.12)] * 5, maxiter=200, rng=0,
    ...            vectorized=True)
    >>> bool(res.fun < 1e-6), res.nfev, res.history.inertia.shape
    (True, 6030, (201, 30))

    The thesis's eq 4.5 (used by the thesis reproduction):

    >>> res = apso(lambda x: float(np.sum(x**2)), [(-5, 5)] * 3, rng=1,
    ...            variant="thesis")
    >>> bool(res.fun < 1e-6), res.nfev
    (True, 3030)
    """
    if variant not in _APSO_VARIANTS:
        raise ValueError(f"variant must be one of {_APSO_VARIANTS}, got "
                         f"{variant!r}")
    d_c1, d_c2, d_wmin, d_wmax = _APSO_DEFAULTS[variant]
    c1 = d_c1 if c1 is None else c1
    c2 = d_c2 if c2 is None else c2
    w_min = d_wmin if w_min is None else w_min
    w_max = d_wmax if w_max is None else w_max
    (lo, hi, popsize, maxiter, c1, c2, gen, x0, ftol,
     patience) = _check_common(func, bounds, popsize, maxiter, c1, c2, rng,
                               callback, x0, ftol, patience, boundary)
    w_min = C.check_real("w_min", w_min, minimum=0.0)
    w_max = C.check_real("w_max", w_max, minimum=0.0)
    if w_min > w_max:
        raise ValueError(f"w_min must be <= w_max, got w_min={w_min}, "
                         f"w_max={w_max}")
    vmax = _check_vmax(vmax, lo, hi)

    def inertia(k, f, pbest_f, gbest_f):
        if variant == "adaptive":
            # eq 4.5 with F_p,i known only as "improved" or not: an improved
            # particle's ratio F_pbest / F_p is 1 (alpha_1 = 1/2), any other
            # particle's is taken as 0 (inf: alpha_1 = 0)
            improved = np.isfinite(f) & (f <= pbest_f)
            return _apso_inertia(np.where(improved, pbest_f, np.inf), pbest_f, gbest_f,
                                 w_min, w_max)
        w_hi = w_max
        if variant == "linear" and maxiter > 1:
            w_hi = w_min + (w_max - w_min) * (maxiter - k) / (maxiter - 1)
        return _apso_inertia(f, pbest_f, gbest_f, w_min, w_hi)

    relocate = None
    if variant == "adaptive":
        relocate = _elitist_relocation(popsize, lo, hi, maxiter, gen)

    return _run_swarm("apso", func, lo, hi, popsize, maxiter, c1, c2,
                      inertia, vmax, boundary, gen, callback, workers,
                      vectorized, x0, ftol, patience, disp, progress,
                      per_particle=True, relocate=relocate,
                      bounded=variant == "adaptive",
                      uninformed_pbest=variant == "adaptive",
                      log_init=_log_decades(lo, hi) if variant == "adaptive"
                      else None)
