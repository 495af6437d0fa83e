"""Argument checking shared by the closed loop and the run functions."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..controllers.base import Controller, Gains
from ..model import STATE_NAMES, QuadrotorModel
from ..params import QuadrotorParams
from ..scenarios import Scenario

__all__ = ["as_scenario", "check_model_controller", "gain_matrix", "param_list",
           "initial_states"]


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
    if isinstance(scenario, (list, tuple)) and any(isinstance(v, Scenario) for v in scenario):
        raise TypeError(f"scenario must be one Scenario (or an initial state), got a "
                        f"{type(scenario).__name__} of {len(scenario)} scenarios: call once per "
                        f"scenario, or simulate_batch for scenarios of one loop structure")
    if isinstance(scenario, (list, tuple, np.ndarray, dict)):
        return Scenario(x0=scenario, t_final=10.0 if t_final is None else t_final,
                        dt=1e-3 if dt is None else dt, name="x0")
    raise TypeError(f"scenario must be a Scenario or an initial state, got {type(scenario).__name__}")


def warn_idle_options(controller, params, stacklevel: int = 3) -> None:
    """A ``RuntimeWarning`` for each option of the law that does nothing when it
    believes ``params`` (:meth:`~quadctl.controllers.base.Controller.idle_options`)."""
    import warnings

    for note in controller.idle_options(params):
        warnings.warn(note, RuntimeWarning, stacklevel=stacklevel)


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


def _indexed(argname: str, i: int, err: Exception) -> Exception:
    """``err`` again, its message prefixed with ``argname[i]: ``."""
    return type(err)(f"{argname}[{i}]: {err}")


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
        rows = []
        for i, g in enumerate(gains):
            try:
                rows.append(_gain_row(controller, g))
            except (TypeError, ValueError) as err:
                raise _indexed("gains", i, err) from None
        if all(r is not None for r in rows):
            return np.stack(rows)
        if any(r is not None for r in rows):
            i = next(j for j, r in enumerate(rows) if r is None)
            raise TypeError(f"gains: a sequence must hold only gain sets (Gains or dicts) or "
                            f"only numbers; gains[{i}] is {type(gains[i]).__name__} "
                            f"{gains[i]!r}")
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
    if a.shape[0] == 0:
        raise ValueError("gains: an empty batch (0 gain sets)")
    bad = ~np.isfinite(a)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise ValueError(f"gains must be finite; gains[{i}][{j}] ({G.names()[j]}) is "
                         f"{float(a[i, j])!r}")
    return a


def believed_params(model: QuadrotorModel, controller) -> QuadrotorParams:
    """What a controller believes when no ``design=`` is given: the parameters of its
    own design model (a law built with ``model=``, e.g. a heavier airframe), else the
    simulated model's."""
    own = getattr(controller, "model", None)
    return own.params if isinstance(own, QuadrotorModel) else model.params


def _check_params_for(model: QuadrotorModel, p: QuadrotorParams, argname: str) -> None:
    """``ValueError`` for parameters the model's equations cannot use.

    The voltage-level motor law divides by the rotor inertia (eq 3.24), so
    it needs ``Jr > 0``; the other levels accept ``Jr = 0`` (no gyroscopic
    term), a legitimate limit.
    """
    if model.actuation == "voltage" and not p.Jr > 0:
        raise ValueError(f"{argname}.Jr must be > 0 for a voltage-level model (the motor law "
                         f"divides by the rotor inertia), got Jr={p.Jr!r}")


def param_list(model: QuadrotorModel, scenario: Scenario | None, params) -> list:
    """Plant parameters as a list of QuadrotorParams (default: the
    scenario's, else the model's).

    ``TypeError`` naming the index of an entry that is not a QuadrotorParams;
    ``ValueError`` for an empty sequence or parameters the model cannot use
    (``Jr = 0`` at the voltage level).
    """
    if params is None:
        p = (scenario.params if scenario is not None else None) or model.params
        _check_params_for(model, p, "params")
        return [p]
    if isinstance(params, QuadrotorParams):
        _check_params_for(model, params, "params")
        return [params]
    if isinstance(params, (str, bytes, Mapping)):
        raise TypeError(f"params must be QuadrotorParams or a sequence of them, got "
                        f"{type(params).__name__}")
    try:
        params = list(params)
    except TypeError:
        raise TypeError(f"params must be QuadrotorParams or a sequence of them, got "
                        f"{type(params).__name__}") from None
    if not params:
        raise ValueError("params: an empty sequence (0 parameter sets)")
    for i, p in enumerate(params):
        if not isinstance(p, QuadrotorParams):
            raise TypeError(f"params[{i}] must be QuadrotorParams, got {type(p).__name__}")
        _check_params_for(model, p, f"params[{i}]")
    return params


def initial_states(model: QuadrotorModel, scenario: Scenario, x0, plist) -> list:
    """Initial plant states for a batch, checked before any work.

    ``x0``: ``None`` (the scenario's), one state (``nx`` entries, or the 12
    rigid-body states of a model with rotor-speed states, which then start
    at each run's hover speed) or a sequence/array of ``B`` of them.
    ``ValueError`` naming ``x0`` (and the index) for a wrong length, a
    ragged batch or a non-finite entry.
    """
    if x0 is None:
        xs = [np.asarray(scenario.initial_state(), dtype=float)]
    else:
        if isinstance(x0, (str, bytes, Mapping)):
            raise TypeError(f"x0 must be an array of initial states, got {type(x0).__name__}")
        try:
            a = np.asarray(x0, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"x0 must be one initial state ({model.nx} numbers) or a "
                             f"sequence of them of equal length, got {x0!r:.200}") from None
        if a.ndim not in (1, 2) or a.size == 0:
            raise ValueError(f"x0 must have shape ({model.nx},) or (B, {model.nx}), got "
                             f"shape {a.shape}")
        xs = [a] if a.ndim == 1 else list(a)
    rigid = len(STATE_NAMES)
    out = []
    B = max(len(xs), len(plist))
    for i in range(B):
        x = xs[i % len(xs)]
        where = "x0" if len(xs) == 1 else f"x0[{i % len(xs)}]"
        if x.size == rigid and model.nx > rigid:
            x = np.concatenate([x, np.full(model.nx - rigid, plist[i % len(plist)].hover_speed)])
        if x.size != model.nx:
            raise ValueError(f"{where} must have {model.nx} entries "
                             f"({', '.join(model.state_names)}) for this model, got {x.size}")
        bad = ~np.isfinite(x)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{where} must be finite; {where}[{j}] ({model.state_names[j]}) "
                             f"is {float(x[j])!r}")
        out.append(x)
    return out
