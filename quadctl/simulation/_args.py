"""Argument checking shared by the closed loop and the run functions."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..controllers.base import Controller, Gains
from ..model import QuadrotorModel
from ..params import QuadrotorParams
from ..scenarios import Scenario

__all__ = ["as_scenario", "check_model_controller", "gain_matrix", "param_list"]


def as_scenario(scenario, t_final=None, dt=None) -> Scenario:
    """A :class:`Scenario` from a scenario (with ``t_final``/``dt`` overrides),
    an initial state or ``None`` (the thesis's 15-degree scenario)."""
    if scenario is None:
        scenario = Scenario.tilt(15.0)
    if isinstance(scenario, Scenario):
        ch = {}
        if t_final is not None:
            ch["t_final"] = t_final
        if dt is not None:
            ch["dt"] = dt
        return scenario.replace(**ch) if ch else scenario
    if isinstance(scenario, (list, tuple, np.ndarray, dict)):
        return Scenario(x0=scenario, t_final=10.0 if t_final is None else t_final,
                        dt=1e-3 if dt is None else dt, name="x0")
    raise TypeError(f"scenario must be a Scenario or an initial state, got {type(scenario).__name__}")


def check_model_controller(model, controller) -> None:
    """``TypeError`` unless ``model`` is a QuadrotorModel and ``controller`` a Controller."""
    if not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a quadctl Controller, got {type(controller).__name__}")


def _gain_row(controller: Controller, g) -> np.ndarray | None:
    """The vector of one gain set given as Gains or a mapping (``None`` otherwise).

    A mapping overrides the controller's current gains by name; an unknown
    name raises ``TypeError`` naming it.
    """
    G = controller.gains_type
    if isinstance(g, G):
        return g.to_vector()
    if isinstance(g, Gains):
        raise TypeError(f"gains must be {G.__name__} for {type(controller).__name__}, "
                        f"got {type(g).__name__}")
    if isinstance(g, Mapping):
        bad = [k for k in g if not isinstance(k, str)]
        if bad:
            raise TypeError(f"gain names must be str, got {bad[0]!r}")
        return controller.gains.replace(**g).to_vector()
    return None


def gain_matrix(controller: Controller, gains) -> np.ndarray:
    """Gains as a ``(B, n_gains)`` array.

    ``gains``: ``None`` (the controller's), a ``gains_type`` instance, a
    mapping gain name -> value (overriding the controller's gains), a
    sequence of those, or an array of shape ``(n_gains,)`` or
    ``(B, n_gains)`` in ``gains_type.names()`` order.
    """
    G = controller.gains_type
    if gains is None:
        return controller.gains.to_vector()[None, :]
    row = _gain_row(controller, gains)
    if row is not None:
        return row[None, :]
    if isinstance(gains, (list, tuple)) and gains:
        rows = [_gain_row(controller, g) for g in gains]
        if all(r is not None for r in rows):
            return np.stack(rows)
        if any(r is not None for r in rows):
            raise TypeError("gains: a sequence must hold only gain sets (Gains or dicts) or "
                            "only numbers")
    try:
        a = np.asarray(gains, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"gains must be a {G.__name__}, a dict of its fields, a sequence of "
                        f"those or an array, got {type(gains).__name__}") from None
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != len(G.names()):
        raise ValueError(f"gains must have {len(G.names())} columns ({list(G.names())}), "
                         f"got shape {np.shape(gains)}")
    if not np.all(np.isfinite(a)):
        raise ValueError("gains must be finite")
    return a


def param_list(model: QuadrotorModel, scenario: Scenario | None, params) -> list:
    """Plant parameters as a list of QuadrotorParams (default: the
    scenario's, else the model's)."""
    if params is None:
        return [(scenario.params if scenario is not None else None) or model.params]
    if isinstance(params, QuadrotorParams):
        return [params]
    try:
        params = list(params)
    except TypeError:
        raise TypeError(f"params must be QuadrotorParams or a sequence of them, got "
                        f"{type(params).__name__}") from None
    for p in params:
        if not isinstance(p, QuadrotorParams):
            raise TypeError(f"params must be QuadrotorParams, got {type(p).__name__}")
    return params
