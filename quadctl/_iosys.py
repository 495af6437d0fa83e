"""One adapter from a CasADi Function to a python-control ``NonlinearIOSystem``.

The model (:func:`quadctl.model.as_iosystem`), a controller
(:meth:`quadctl.controllers.base.Controller.as_iosystem`) and a closed loop
(:meth:`quadctl.simulation.ClosedLoop.as_iosystem`) are each one CasADi
Function ``g(x, u, *numbers) -> (x', y)``; :func:`nlsys` hands it to
python-control, with every number a python-control parameter (so
``control.input_output_response(sys, ..., params={"mass": 0.55})`` changes
one without rebuilding).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["nlsys"]


def nlsys(g, *, states: Sequence[str], inputs: Sequence[str], outputs: Sequence[str],
          params: Sequence, name: str, strict: bool = False, **kw):
    """``g(x, u, *numbers) -> (x', y)`` as a ``control.NonlinearIOSystem``.

    Parameters
    ----------
    g : casadi.Function
        Inputs: the state, the input vector, then one vector per entry of
        ``params``; outputs: the state derivative and the output vector.
    states, inputs, outputs : sequence of str
        Labels (no states: a static system, ``g``'s first input is empty).
    params : sequence of (names, defaults)
        Per number vector of ``g``: the python-control parameter names of
        its entries and their default values.
    name : str
        System name.
    strict : bool
        Refuse python-control parameter names that are none of ``params``'
        (``ValueError`` at simulation time, naming them); otherwise they are
        ignored, as python-control's own systems do: an interconnection hands
        every subsystem the parameters of all of them, so a system meant to be
        interconnected must not be strict.
    **kw
        Passed to :func:`control.nlsys`.

    Returns
    -------
    control.NonlinearIOSystem

    Examples
    --------
    >>> import casadi as ca, control as ct
    >>> x, u, a = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("a")
    >>> g = ca.Function("g", [x, u, a], [-a * x + u, x])
    >>> sys = nlsys(g, states=["x"], inputs=["u"], outputs=["y"], params=[(["a"], [2.0])],
    ...             name="lag")
    >>> float(sys.dynamics(0.0, [1.0], [0.0], {"a": 3.0})[0])
    -3.0
    """
    import control

    groups = [(tuple(n), np.asarray(v, dtype=float).ravel()) for n, v in params]
    defaults = {}
    for names, vals in groups:
        if len(names) != vals.size:
            raise ValueError(f"params: {len(names)} names for {vals.size} values")
        defaults.update(zip(names, (float(v) for v in vals)))
    known = set(defaults)

    def _numbers(prm):
        if not prm:
            return [v for _, v in groups]
        if strict and not set(prm) <= known:
            raise ValueError(f"params: unknown name(s) {sorted(set(prm) - known)}; expected "
                             f"{[list(n) for n, _ in groups]}")
        return [np.array([float(prm.get(n, defaults[n])) for n in names]) for names, _ in groups]

    def _eval(x, u, prm):
        return g(np.asarray(x, dtype=float).ravel(), np.asarray(u, dtype=float).ravel(),
                 *_numbers(prm))

    def updfcn(t, x, u, prm):
        return np.asarray(_eval(x, u, prm)[0], dtype=float).ravel()

    def outfcn(t, x, u, prm):
        return np.asarray(_eval(x, u, prm)[1], dtype=float).ravel()

    extra = {"states": list(states)} if states else {}
    return control.nlsys(updfcn if states else None, outfcn, inputs=list(inputs),
                         outputs=list(outputs), params=defaults, name=name, **extra, **kw)
