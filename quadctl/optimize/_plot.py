"""Convergence plot for optimizer results (matplotlib imported lazily)."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_convergence"]


def plot_convergence(results, ax=None, *, xaxis="iteration"):
    """Draw the best cost against iteration for several runs on one axes.

    Parameters
    ----------
    results : dict of str -> OptimizeResult
        Label -> result of :func:`pso`, :func:`apso` or
        :func:`differential_evolution` (anything with ``history.best``).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; a new figure is created if None.
    xaxis : {'iteration', 'nfev'}, optional
        Plot against the iteration number or the cumulative number of cost
        evaluations (fairer when population sizes differ).

    Returns
    -------
    matplotlib.axes.Axes
        The axes, with a log y-axis when every plotted cost is positive
        (``'symlog'`` otherwise, since zero or negative costs have no log).

    Examples
    --------
    >>> import numpy as np
    >>> from quadctl.optimize import pso, apso
    >>> f = lambda x: float(np.sum(x**2)) + 1.0
    >>> runs = {"pso": pso(f, [(-5, 5)] * 2, maxiter=20, rng=0),
    ...         "apso": apso(f, [(-5, 5)] * 2, maxiter=20, rng=0)}
    >>> ax = plot_convergence(runs)
    >>> ax.get_yscale(), len(ax.get_lines())
    ('log', 2)
    """
    if xaxis not in ("iteration", "nfev"):
        raise ValueError(f"xaxis must be 'iteration' or 'nfev', got "
                         f"{xaxis!r}")
    if not hasattr(results, "items"):
        raise TypeError(f"results must be a dict label -> result, got "
                        f"{type(results).__name__}")
    if ax is None:
        import matplotlib.pyplot as plt
        _, ax = plt.subplots()
    positive = True
    for label, res in results.items():
        h = res.history
        y = np.asarray(h.best, dtype=float)
        x = (np.arange(y.size) if xaxis == "iteration"
             else np.asarray(h.nfev))
        ok = np.isfinite(y)
        positive &= bool(np.all(y[ok] > 0))
        ax.plot(x[ok], y[ok], label=str(label))
    ax.set_yscale("log" if positive else "symlog")
    ax.set_xlabel("iteration" if xaxis == "iteration"
                  else "cost evaluations")
    ax.set_ylabel("best cost")
    ax.legend()
    return ax
