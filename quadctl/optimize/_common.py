"""Machinery shared by the quadctl optimizers (private).

Input validation, the cost evaluator (serial / vectorized / worker pools,
NaN handling, shape checks), progress bars, history recording and the
stopping rules.  Nothing here evaluates the cost before validation is done.
"""

from __future__ import annotations

import math
import numbers
import os
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import scipy.optimize

from .result import OptimizeHistory, OptimizeResult

# status codes (see OptimizeResult.status)
STATUS_MAXITER = 0
STATUS_STAGNATION = 1
STATUS_CALLBACK = 2
STATUS_INTERRUPTED = 3
STATUS_NOFINITE = 4


# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------
def check_func(func):
    if not callable(func):
        raise TypeError(f"func must be callable, got {type(func).__name__}: "
                        f"{func!r}")


def check_bounds(bounds):
    """Return (low, high) float arrays from a sequence of pairs or Bounds."""
    if isinstance(bounds, scipy.optimize.Bounds):
        lo = np.atleast_1d(np.asarray(bounds.lb, dtype=float))
        hi = np.atleast_1d(np.asarray(bounds.ub, dtype=float))
        lo, hi = np.broadcast_arrays(lo, hi)
        lo, hi = lo.astype(float).copy(), hi.astype(float).copy()
    else:
        try:
            b = np.asarray(bounds, dtype=float)
        except (TypeError, ValueError) as e:
            raise TypeError(
                "bounds must be a sequence of (low, high) pairs or a "
                f"scipy.optimize.Bounds, got {bounds!r}") from e
        if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
            raise ValueError(
                "bounds must be a sequence of (low, high) pairs, shape "
                f"(ndim, 2); got an array of shape {b.shape}")
        lo, hi = b[:, 0].copy(), b[:, 1].copy()
    if lo.ndim != 1 or lo.size < 1:
        raise ValueError(f"bounds must describe at least one dimension, got "
                         f"{bounds!r}")
    bad = ~(np.isfinite(lo) & np.isfinite(hi))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"bounds must be finite: bounds[{i}] = ({lo[i]}, {hi[i]})")
    bad = lo > hi
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"bounds[{i}] has low > high: ({lo[i]}, {hi[i]})")
    return lo, hi


def check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int, got "
                        f"{type(value).__name__}: {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def check_real(name, value, minimum=None, allow_equal=True):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got "
                        f"{type(value).__name__}: {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if minimum is not None:
        if value < minimum or (not allow_equal and value == minimum):
            op = ">=" if allow_equal else ">"
            raise ValueError(f"{name} must be {op} {minimum}, got {value}")
    return value


def check_rng(rng):
    """A numpy Generator from a seed / SeedSequence / Generator / None."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, np.random.RandomState):
        raise TypeError(
            "rng must be a seed or a numpy.random.Generator; got a legacy "
            "numpy.random.RandomState (use numpy.random.default_rng(seed))")
    if rng is None or isinstance(rng, (np.random.SeedSequence,
                                       np.random.BitGenerator)):
        return np.random.default_rng(rng)
    if isinstance(rng, bool):
        raise TypeError(f"rng must be a seed or a numpy.random.Generator, "
                        f"got {rng!r}")
    if isinstance(rng, numbers.Integral):
        if rng < 0:
            raise ValueError(f"rng seed must be non-negative, got {rng}")
        return np.random.default_rng(int(rng))
    if (isinstance(rng, (list, tuple, np.ndarray)) and len(rng) > 0
            and all(isinstance(s, numbers.Integral)
                    and not isinstance(s, bool) for s in np.ravel(rng))):
        if np.any(np.asarray(rng) < 0):
            raise ValueError(f"rng seed must be non-negative, got {rng!r}")
        return np.random.default_rng(rng)
    raise TypeError(f"rng must be None, an int seed, a SeedSequence or a "
                    f"numpy.random.Generator, got {type(rng).__name__}: "
                    f"{rng!r}")


def check_x0(x0, lo, hi):
    if x0 is None:
        return None
    try:
        x = np.asarray(x0, dtype=float).reshape(-1).copy()
    except (TypeError, ValueError) as e:
        raise TypeError(f"x0 must be array-like of floats, got {x0!r}") from e
    if x.shape != lo.shape:
        raise ValueError(f"x0 must have shape {lo.shape} (one value per "
                         f"bound), got shape {np.shape(x0)}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be finite, got {x0!r}")
    out = (x < lo) | (x > hi)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise ValueError(f"x0[{i}] = {x[i]} is outside bounds[{i}] = "
                         f"({lo[i]}, {hi[i]})")
    return x


def check_stopping(ftol, patience):
    ftol = check_real("ftol", ftol, minimum=0.0)
    if patience is not None:
        patience = check_int("patience", patience, 1)
    return ftol, patience


def check_callback(callback):
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable or None, got "
                        f"{type(callback).__name__}: {callback!r}")


# --------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------
def accepts_bound(func) -> bool:
    """Whether a vectorized ``func`` takes the ``bound=`` keyword (see :func:`quadctl.pso`)."""
    return getattr(func, "accepts_bound", False) is True


def _resolve_futures(results):
    """Resolve Future-like items (objects with .result()) in order."""
    out = list(results)
    return [r.result() if hasattr(r, "result") and callable(r.result)
            else r for r in out]


class Mapper:
    """Owns the map used for evaluation: builtin map, a pool, or user's.

    ``workers`` is 1 (serial), -1 (all cores), an int > 1 (a process pool of
    that size, created here and closed in :meth:`close`), or a map-like
    callable ``workers(func, iterable)`` (``multiprocessing.Pool.map``,
    ``concurrent.futures.Executor.map``, a Dask client's ``map`` — Future
    results are resolved with ``.result()``).
    """

    def __init__(self, workers, func, vectorized):
        self.executor = None
        self.nblocks = 1
        if callable(workers):
            if vectorized:
                raise TypeError(
                    "vectorized=True cannot be combined with a map-like "
                    "workers callable; parallelise inside func or pass an "
                    "int workers (the swarm is then split into row blocks)")
            self.map = workers
            return
        if isinstance(workers, bool) or not isinstance(workers,
                                                       numbers.Integral):
            raise TypeError(f"workers must be an int or a map-like callable "
                            f"workers(func, iterable), got "
                            f"{type(workers).__name__}: {workers!r}")
        n = int(workers)
        if n == -1:
            n = os.cpu_count() or 1
        if n < 1:
            raise ValueError(f"workers must be -1, 1 or a positive int, "
                             f"got {workers}")
        if n == 1:
            self.map = None
            return
        try:
            pickle.dumps(func)
        except Exception as e:  # noqa: BLE001 - report any pickling failure
            raise TypeError(
                f"workers={workers} evaluates func in a process pool, so "
                f"func must be picklable (a module-level function or a "
                f"functools.partial of one), but pickling failed: {e}. For "
                f"threads pass workers=concurrent.futures.ThreadPoolExecutor"
                f"(n).map") from e
        self.nblocks = n
        self.executor = ProcessPoolExecutor(max_workers=n)

        def _pool_map(f, items):
            items = list(items)
            chunk = max(1, math.ceil(len(items) / n))
            return self.executor.map(f, items, chunksize=chunk)

        self.map = _pool_map

    def close(self, cancel=False):
        if self.executor is not None:
            self.executor.shutdown(wait=not cancel, cancel_futures=cancel)
            self.executor = None


def _to_scalar(value, x):
    if value is None or isinstance(value, (str, bytes)):
        raise TypeError(f"func must return a real scalar, got "
                        f"{type(value).__name__}: {value!r} at x = {x!r}")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise TypeError(f"func must return a real scalar, got "
                        f"{type(value).__name__}: {value!r} at x = {x!r}"
                        ) from e
    if a.size != 1:
        raise ValueError(f"func must return a scalar (or use "
                         f"vectorized=True), got an array of shape {a.shape} "
                         f"at x = {x!r}")
    return float(a.reshape(()))


class Evaluator:
    """Evaluate a batch X (n, ndim) -> costs (n,), with bookkeeping.

    NaN costs become +inf (worst); NaN and +-inf are counted in
    ``n_nonfinite``/``n_nan``.  The best point ever evaluated is tracked so an
    interrupted run can still report it.
    """

    def __init__(self, func, ndim, vectorized, mapper):
        self.func = func
        self.ndim = ndim
        self.vectorized = bool(vectorized)
        self.mapper = mapper
        self.nfev = 0
        self.n_nonfinite = 0
        self.n_nan = 0
        self.best_x = None
        self.best_f = np.inf

    def _vectorized_call(self, X, bound=None):
        out = np.asarray(self.func(X) if bound is None else self.func(X, bound=bound))
        expected = (X.shape[0],)
        if out.shape != expected:
            raise ValueError(
                f"vectorized func must return shape {expected} for X of "
                f"shape {X.shape} (popsize, ndim) — one cost per row; "
                f"got shape {out.shape}")
        try:
            return out.astype(float)
        except (TypeError, ValueError) as e:
            raise TypeError(f"vectorized func must return real numbers, got "
                            f"dtype {out.dtype}") from e

    def __call__(self, X, bound=None):
        X = np.asarray(X, dtype=float)
        Xc = X.copy()  # func gets a copy: it may keep or modify it
        n = X.shape[0]
        if self.vectorized:
            if self.mapper.map is None or self.mapper.nblocks == 1:
                if bound is not None and accepts_bound(self.func):
                    f = self._vectorized_call(Xc, np.array(bound, dtype=float))
                else:
                    f = self._vectorized_call(Xc)
            else:
                blocks = [b for b in np.array_split(Xc, self.mapper.nblocks)
                          if b.shape[0]]
                parts = _resolve_futures(
                    self.mapper.map(self.func, blocks))
                f = np.concatenate([
                    self._check_block(p, b) for p, b in zip(parts, blocks)])
        else:
            rows = list(Xc)
            if self.mapper.map is None:
                raw = [self.func(r) for r in rows]
            else:
                raw = _resolve_futures(self.mapper.map(self.func, rows))
            if len(raw) != n:
                raise ValueError(
                    f"the workers map returned {len(raw)} results for {n} "
                    f"points; it must behave like map(func, iterable)")
            f = np.array([_to_scalar(v, r) for v, r in zip(raw, rows)],
                         dtype=float)
        neg = np.isneginf(f)
        if neg.any():
            i = int(np.flatnonzero(neg)[0])
            raise ValueError(f"func returned -inf at x = {X[i]!r}: the objective is "
                             f"unbounded below there, so there is no minimum to find "
                             f"(return +inf or NaN for a point that is to be avoided)")
        nan = np.isnan(f)
        self.n_nan += int(nan.sum())
        self.n_nonfinite += int((~np.isfinite(f)).sum())
        f[nan] = np.inf
        self.nfev += n
        i = int(np.argmin(f))
        if f[i] < self.best_f or self.best_x is None:
            self.best_f = float(f[i])
            self.best_x = X[i].copy()
        return f

    def _check_block(self, out, block):
        out = np.asarray(out)
        expected = (block.shape[0],)
        if out.shape != expected:
            raise ValueError(
                f"vectorized func must return shape {expected} for X of "
                f"shape {block.shape} (popsize, ndim); got shape {out.shape}")
        return out.astype(float)

    def nonfinite_note(self):
        if not self.n_nonfinite:
            return ""
        n_inf = self.n_nonfinite - self.n_nan
        parts = []
        if self.n_nan:
            parts.append(f"{self.n_nan} returned NaN (treated as +inf)")
        if n_inf:
            parts.append(f"{n_inf} returned +-inf")
        return (f"; {self.n_nonfinite} of {self.nfev} evaluations were "
                f"non-finite: " + ", ".join(parts))


# --------------------------------------------------------------------------
# progress, history, stopping
# --------------------------------------------------------------------------
def Progress(progress, total, desc, disp):
    """The optimizers' progress: :class:`quadctl._progress.Progress` with
    ``progress`` (None, a bool or a tqdm-like class) as its bar and scipy's
    ``disp`` lines."""
    from .._progress import Progress as _P

    return _P(desc, total, enabled=progress not in (None, False), bar=progress, disp=disp)


def diversity(X, diag):
    if X.shape[0] == 0 or diag == 0:
        return 0.0
    c = X.mean(axis=0)
    return float(np.mean(np.linalg.norm(X - c, axis=1)) / diag)


def finite_mean(f):
    g = f[np.isfinite(f)]
    return float(g.mean()) if g.size else float("nan")


class Recorder:
    """Accumulates the history rows."""

    def __init__(self, diag, with_inertia):
        self.diag = diag
        self.best, self.mean, self.div, self.nfev = [], [], [], []
        self.inertia = [] if with_inertia else None

    def add(self, best, energies, X, nfev, inertia=None):
        self.best.append(float(best))
        self.mean.append(finite_mean(energies))
        self.div.append(diversity(X, self.diag))
        self.nfev.append(int(nfev))
        if self.inertia is not None:
            self.inertia.append(inertia)

    def history(self):
        inertia = None
        if self.inertia is not None:
            inertia = np.array(self.inertia, dtype=float)
        return OptimizeHistory(best=np.array(self.best),
                               mean=np.array(self.mean),
                               diversity=np.array(self.div),
                               nfev=np.array(self.nfev),
                               inertia=inertia)


def stagnated(best, ftol, patience):
    """True when best improved by <= ftol*|old| over `patience` iterations."""
    if patience is None or len(best) <= patience:
        return False
    old, new = best[-1 - patience], best[-1]
    if not (math.isfinite(old) and math.isfinite(new)):
        return False
    return (old - new) <= ftol * abs(old)


def stagnation_message(ftol, patience):
    return (f"stagnation: the best cost improved by at most ftol={ftol:g} "
            f"(relative) over the last patience={patience} iterations")


def _wants_result(callback) -> bool:
    """scipy's rule: a callback whose signature is one parameter named
    ``intermediate_result`` gets the OptimizeResult; any other gets ``xk``."""
    import inspect

    try:
        params = list(inspect.signature(callback).parameters.values())
    except (TypeError, ValueError):
        return True
    names = [p.name for p in params]
    kinds = {p.kind for p in params}
    return names == ["intermediate_result"] or "intermediate_result" in names or (
        inspect.Parameter.VAR_KEYWORD in kinds and not names[:1] == ["xk"])


def call_callback(callback, intermediate):
    """Call the user callback as scipy does (``callback(intermediate_result=res)``, or
    ``callback(xk)`` for a callback of another signature); True if it asked to stop
    (StopIteration, or a ``True`` return of an ``xk`` callback, as scipy's
    ``differential_evolution``)."""
    if callback is None:
        return False
    try:
        if _wants_result(callback):
            callback(intermediate_result=intermediate)
        else:
            return bool(callback(intermediate.x))
    except StopIteration:
        return True
    return False


def finish(result_kw, evaluator, status, message):
    """Common end-of-run bookkeeping: success flag, message, counters."""
    fun = result_kw["fun"]
    if not fun < np.inf and status in (STATUS_MAXITER,
                                           STATUS_STAGNATION):
        status = STATUS_NOFINITE
        message = "no finite cost was found"
    success = status in (STATUS_MAXITER, STATUS_STAGNATION)
    result_kw.update(success=success, status=status,
                     message=message + evaluator.nonfinite_note(),
                     nfev=evaluator.nfev,
                     n_nonfinite=evaluator.n_nonfinite)
    return OptimizeResult(**result_kw)
