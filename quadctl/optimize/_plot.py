"""Convergence plot for optimizer and tuning results (matplotlib imported lazily)."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_convergence"]


def _history(label, res):
    h = getattr(res, "history", None)
    if h is None or not hasattr(h, "best"):
        raise TypeError(
            f"results[{label!r}] has no optimizer history (history.best): expected an "
            f"OptimizeResult of pso/apso/differential_evolution or a TuningResult, got "
            f"{type(res).__name__}")
    return h


def _is_tuning(res) -> bool:
    """A TuningResult, duck-typed (the tuning layer is not imported here)."""
    return hasattr(res, "optimizer_result") and hasattr(res, "scenarios")


def _cost_label(results) -> str:
    """"best cost", named by the tunings' cost and horizon when they all share them."""
    names, horizons = set(), set()
    for res in results.values():
        if not _is_tuning(res):
            return "best cost"
        response = getattr(res, "response", None)
        names.add(getattr(response, "cost_name", "") or "")
        horizons.add(tuple(float(getattr(s, "t_final", np.nan)) for s in res.scenarios))
    if len(names) != 1 or len(horizons) != 1:
        return "best cost"
    name, horizon = names.pop(), horizons.pop()
    label = f"best cost: {name}" if name else "best cost"
    if len(horizon) == 1 and np.isfinite(horizon[0]):
        label += f" over {horizon[0]:g} s"
    elif len(horizon) > 1:
        label += f", summed over {len(horizon)} scenarios ({', '.join(f'{h:g}' for h in horizon)} s)"
    return label


def plot_convergence(results, ax=None, *, xaxis="iteration", ylabel=None):
    """Draw the best cost against iteration for one or several runs on one axes.

    Parameters
    ----------
    results : OptimizeResult, TuningResult or dict of str -> either
        A result of :func:`pso`, :func:`apso` or
        :func:`differential_evolution` (anything with ``history.best``), a
        :class:`~quadctl.tuning.TuningResult` of :func:`quadctl.tune`, or a
        dict label -> such results.  A single result is labelled with its
        ``method`` (``"pso"``...; ``"run"`` if it has none).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; a new figure (constrained layout, so no label is
        clipped) is created if None.
    xaxis : {'iteration', 'nfev'}, optional
        Plot against the iteration number or the cumulative number of cost
        evaluations (fairer when population sizes differ).
    ylabel : str, optional
        Label of the cost axis.  Default ``"best cost"``; for tuning results
        that share a cost and a horizon, named by them, e.g.
        ``"best cost: eq 5.1 (integrated) over 10 s"``.

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with a log y-axis when every plotted cost is positive
        (``'symlog'`` otherwise, since zero or negative costs have no log).

    Raises
    ------
    ValueError
        Unknown `xaxis`, or an empty dict.
    TypeError
        A result without an optimizer history.

    Examples
    --------
    >>> import numpy as np
    >>> from quadctl.optimize import pso, apso
    >>> f = lambda x: float(np.sum(x**2)) + 1.0
    >>> runs = {"pso": pso(f, [(-5, 5)] * 2, maxiter=20, rng=0),
    ...         "apso": apso(f, [(-5, 5)] * 2, maxiter=20, rng=0)}
    >>> ax = plot_convergence(runs)
    >>> ax.get_yscale(), len(ax.get_lines()), ax.get_ylabel()
    ('log', 2, 'best cost')

    A tuning result names its cost and horizon:

    >>> import quadctl as qc
    >>> res = qc.tune(qc.PID(), {"roll_kp": (1, 100), "roll_kd": (1, 50)},
    ...               qc.Scenario.tilt(15, t_final=1.0), method="pso", popsize=4,
    ...               maxiter=2, rng=1)
    >>> plot_convergence(res).get_ylabel()
    'best cost: eq 5.1 (integrated) over 1 s'
    """
    if xaxis not in ("iteration", "nfev"):
        raise ValueError(f"xaxis must be 'iteration' or 'nfev', got "
                         f"{xaxis!r}")
    if hasattr(getattr(results, "history", None), "best"):
        # one result (scipy's OptimizeResult is a dict: test for the history first)
        results = {str(getattr(results, "method", "") or "run"): results}
    elif not hasattr(results, "items"):
        raise TypeError(f"results must be an optimizer or tuning result or a dict label -> "
                        f"result, got {type(results).__name__}")
    if len(results) == 0:
        raise ValueError("results is empty: pass at least one result")
    if ylabel is not None and not isinstance(ylabel, str):
        raise TypeError(f"ylabel must be a str, got {ylabel!r}")
    histories = {label: _history(label, res) for label, res in results.items()}
    if ax is None:
        import matplotlib.pyplot as plt
        _, ax = plt.subplots(layout="constrained")
    positive = True
    for label, h in histories.items():
        y = np.asarray(h.best, dtype=float)
        x = (np.arange(y.size) if xaxis == "iteration"
             else np.asarray(h.nfev))
        ok = np.isfinite(y)
        positive &= bool(np.all(y[ok] > 0))
        ax.plot(x[ok], y[ok], label=str(label))
    ax.set_yscale("log" if positive else "symlog")
    ax.set_xlabel("iteration" if xaxis == "iteration"
                  else "cost evaluations")
    ax.set_ylabel(_cost_label(results) if ylabel is None else ylabel)
    ax.legend()
    return ax
