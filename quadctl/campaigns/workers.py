"""Where a campaign's samples run: local threads, a map-like callable, or a Dask cluster.

A campaign's samples are drawn up front, in one fixed order, by the
campaign's ``rng``; they are then cut into chunks of ``chunk_size``
samples (a size that does not depend on the workers) and each chunk is
one task, a pure function of the chunk's numbers.  Every sample is
computed by the same compiled code whatever the chunk, the thread or the
process it lands in, so a campaign gives the same results bit for bit on
one thread, two threads, a process pool or a Dask cluster.

``workers`` may be

* ``None``: every local core (threads of the compiled batch);
* an ``int``: that many local threads;
* an object with ``submit`` and ``gather`` (a Dask ``distributed.Client``):
  one task per chunk, gathered in order;
* an object with a ``map`` method (``concurrent.futures`` executors,
  ``multiprocessing`` pools): ``workers.map(task, chunks)``;
* a callable ``workers(task, chunks)`` (scipy's convention, e.g. the
  ``map`` builtin).

For a pool of processes or a cluster the task and its arguments are
pickled; the model travels as its constructor arguments and is rebuilt,
once per process, on the worker.  A worker compiles the campaign's loop
on its first task (or loads it from the disk cache it shares with the
other processes of the machine).

Examples
--------
>>> chunks(10, 4)
[slice(0, 4, None), slice(4, 8, None), slice(8, 10, None)]
>>> run_tasks(lambda a, b: a + b, [(1, 2), (3, 4)], workers=map)
[3, 7]
"""

from __future__ import annotations

import os
from .._validate import is_int

__all__ = ["chunks", "local_threads", "run_tasks", "is_distributed"]


def chunks(n: int, chunk_size: int) -> list:
    """Consecutive slices of ``range(n)`` of ``chunk_size`` (the last may be shorter).

    Parameters
    ----------
    n : int
        Number of samples.
    chunk_size : int
        Samples per task (positive).

    Returns
    -------
    list of slice
    """
    if not is_int(chunk_size) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive int, got {chunk_size!r}")
    chunk_size = int(chunk_size)
    return [slice(i, min(i + chunk_size, n)) for i in range(0, n, chunk_size)]


def is_distributed(workers) -> bool:
    """Whether ``workers`` is a Dask-style client (``submit`` and ``gather``)."""
    return hasattr(workers, "submit") and hasattr(workers, "gather")


def local_threads(workers) -> int | None:
    """The number of local threads ``workers`` asks for, or ``None`` if it is not local.

    Raises
    ------
    ValueError
        For an int below 1.
    TypeError
        For anything that is neither None, an int, a client, an object
        with ``map`` nor a callable.
    """
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool):
        raise TypeError(f"workers must be an int, a map-like callable or a Dask client, "
                        f"got {workers!r}")
    if isinstance(workers, int):
        if workers < 1:
            raise ValueError(f"workers must be a positive int, got {workers!r}")
        return workers
    if is_distributed(workers) or hasattr(workers, "map") or callable(workers):
        return None
    raise TypeError(f"workers must be None, an int, a map-like callable, an object with "
                    f"map/submit (an executor, a pool, a Dask client), got "
                    f"{type(workers).__name__}")


def _star(args):
    i, fn, rest = args[0], args[1], args[2:]
    return i, fn(*rest)


def _in_order(pairs, n: int, workers) -> list:
    """The results of ``(index, result)`` pairs in task order; every task exactly once."""
    try:
        pairs = list(pairs)
        got = [int(i) for i, _ in pairs]
    except (TypeError, ValueError):
        raise RuntimeError(f"workers ({type(workers).__name__}) returned something other than "
                           f"the tasks' results (each an (index, result) pair)") from None
    if sorted(got) != list(range(n)):
        missing = sorted(set(range(n)) - set(got))
        extra = sorted(i for i in set(got) if got.count(i) > 1 or not 0 <= i < n)
        raise RuntimeError(
            f"workers ({type(workers).__name__}) returned {len(got)} results for {n} tasks"
            + (f"; missing tasks {missing[:10]}" if missing else "")
            + (f"; tasks returned twice or unknown {extra[:10]}" if extra else "")
            + ": a map must return one result per task")
    out = [None] * n
    for i, r in pairs:
        out[int(i)] = r
    return out


def run_tasks(fn, tasks: list, workers=None) -> list:
    """``[fn(*t) for t in tasks]``, run where ``workers`` says, results in task order.

    Parameters
    ----------
    fn : callable
        A picklable (module-level) function for pools and clusters.
    tasks : list of tuple
        Positional arguments of each call.
    workers : see the module docstring
        ``None`` or an int runs the tasks one after the other in this
        process (the caller gives each its threads).

    Returns
    -------
    list

    Raises
    ------
    RuntimeError
        ``workers`` returned another number of results than tasks, or a
        task's result twice (each result carries its task's index, so a
        map that returns them out of order is put back in order).
    """
    threads = local_threads(workers)
    if threads is not None:
        return [fn(*t) for t in tasks]
    packed = [(i, fn, *t) for i, t in enumerate(tasks)]
    if is_distributed(workers):
        futures = [workers.submit(_star, p) for p in packed]
        return _in_order(workers.gather(futures), len(tasks), workers)
    if hasattr(workers, "map"):
        return _in_order(workers.map(_star, packed), len(tasks), workers)
    return _in_order(workers(_star, packed), len(tasks), workers)
