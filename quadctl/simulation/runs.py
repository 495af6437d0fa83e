"""The run functions: :func:`simulate`, :func:`simulate_batch` and :func:`evaluate_cost`.

Each prepares the numbers of a run (gains, plant parameters, initial
states, the scenario vector), calls the cached :class:`ClosedLoop`'s rolled
Function once for the whole batch, and unpacks the result.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ..controllers.base import REF_CHANNELS, Controller
from ..costs import get_cost
from ..model import _INPUT_NAMES, QuadrotorModel
from ._args import as_scenario, check_model_controller, gain_matrix, param_list
from .closedloop import _call, closed_loop
from .results import CostResult, SimulationResult

__all__ = ["simulate", "simulate_batch", "evaluate_cost"]


def _x0_list(model, scenario, x0s, plist):
    if x0s is None:
        x0s = [scenario.initial_state()]
    else:
        a = np.asarray(x0s, dtype=float)
        x0s = [a] if a.ndim == 1 else list(a)
    out = []
    B = max(len(x0s), len(plist))
    for i in range(B):
        x = np.asarray(x0s[i % len(x0s)], float).ravel()
        if x.size == 12 and model.nx == 16:
            x = np.concatenate([x, np.full(4, plist[i % len(plist)].hover_speed)])
        if x.size != model.nx:
            raise ValueError(f"x0 must have {model.nx} entries for this model, got {x.size}")
        out.append(x)
    return out


def _ref0(cl, S):
    R = np.asarray(cl.ref_fn(0.0, S))
    return {c: tuple(R[i]) for i, c in enumerate(REF_CHANNELS)}


def _prepare(model, controller, scenario, gains, params, x0, cost, backend):
    check_model_controller(model, controller)
    cl = closed_loop(model, controller, scenario, cost, backend)
    K = gain_matrix(controller, gains)
    plist = param_list(model, scenario, params)
    xs = _x0_list(model, scenario, x0, plist)
    sizes = {len(K), len(plist), len(xs)} - {1}
    if len(sizes) > 1:
        raise ValueError(f"batch sizes disagree: {len(K)} gain sets, {len(plist)} parameter sets, "
                         f"{len(xs)} initial states (each must be 1 or the same B)")
    B = max(len(K), len(plist), len(xs))
    S = cl.scenario_vector(scenario, cl.cost if cost is None else get_cost(cost))
    ref0 = _ref0(cl, S)
    Z0 = np.stack([np.concatenate([x, controller.initial_state(x, ref0), [0.0, 1.0, 0.0]])
                   for x in xs])
    P = np.stack([p.to_vector() for p in plist])
    PC = model.params.to_vector()
    # every batched input has B rows (CasADi's map needs all or one)
    Z0, K, P = (np.ascontiguousarray(np.broadcast_to(a, (B, a.shape[1])) if len(a) == 1 and B > 1
                                     else a) for a in (Z0, K, P))
    return cl, B, Z0, K, P, PC, S, plist


def _tile(B, *vectors):
    """Shared inputs repeated for each of the B mapped evaluations."""
    return [np.tile(v, (B, 1)) if B > 1 else v for v in vectors]


def _workers(workers, B):
    if workers is None:
        workers = os.cpu_count() or 1
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    return min(workers, B)


def _unpack(cl, Z, Y, scenario, controller, params, label, cost_name, model):
    """Z: (N + 1, nz) augmented states and Y: (N + 1, ny) outputs at each sample."""
    nx, nc = cl.nx, cl.nc
    n_ok = int(round(Z[-1, nx + nc + 2]))  # accepted steps
    diverged = n_ok < cl.N
    n = n_ok + 1
    S = Z[:n]  # (n, nz): the columns below are views
    Yv = Y[:n]  # outputs at z_0..z_n_ok (a frozen run repeats its last good sample)
    t = np.arange(n) * cl.dt
    return SimulationResult(
        t=t, x=S[:, :nx], xc=S[:, nx:nx + nc], u=Yv[:, 0:4], wrench=Yv[:, 4:8],
        omega=Yv[:, 8:12], saturated=Yv[:, 12:16] > 0.5, references=Yv[:, 16:22],
        disturbance=Yv[:, 22:28],
        cost=math.inf if diverged else float(S[-1, nx + nc]),
        diverged=diverged, t_diverged=(n_ok + 1) * cl.dt if diverged else None,
        state_names=model.state_names, controller_state_names=tuple(controller.state_names),
        input_names=_INPUT_NAMES[controller.output], params=params, label=label,
        scenario=scenario.name, controller=type(controller).__name__, cost_name=cost_name)


def simulate(model: QuadrotorModel, controller: Controller, scenario=None, t_final=None,
             dt=None, *, gains=None, params=None, cost=None, backend="auto",
             label: str = "") -> SimulationResult:
    """Simulate one closed loop with fixed-step RK4.

    Parameters
    ----------
    model : QuadrotorModel
    controller : Controller
    scenario : Scenario or array_like, optional
        A :class:`~quadctl.scenarios.Scenario`, or an initial state (then the
        references hold the initial values).  Default: the thesis's 15-degree
        scenario.
    t_final, dt : float, optional
        Override the scenario's horizon and step [s].
    gains : Gains or dict, optional
        Override the controller's gains: a ``controller.gains_type``, or a
        dict gain name -> value that replaces those gains of the
        controller's (an unknown name raises ``TypeError``).
    params : QuadrotorParams, optional
        Plant parameters (default: the scenario's, else the model's).  The
        controller always uses the model's nominal parameters.
    cost : Cost or str, optional
        Running cost to integrate (default eq 5.1, ``"thesis"``).
    backend : {"auto", "c", "vm"}
        Compiled C (cached) or CasADi's VM.
    label : str
        Name of the run in tables and plots.

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> import quadctl as qc
    >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID.preset("apso"), qc.Scenario.tilt(15),
    ...                 t_final=2.0)
    >>> float(r.t[-1]), r.x.shape
    (2.0, (2001, 12))
    """
    scenario = as_scenario(scenario, t_final, dt)
    if gains is not None and not isinstance(gains, (controller.gains_type, dict)):
        raise TypeError(f"gains must be a {controller.gains_type.__name__} or a dict of its "
                        f"fields, got {type(gains).__name__}")
    cl, B, Z0, K, P, PC, S, plist = _prepare(model, controller, scenario, gains, params,
                                             None, cost, backend)
    N = cl.N
    Z, Y = _call(cl.traj, [Z0[0], K[0], P[0], PC, S], [(N + 1, cl.nz), (N + 1, cl.ny)])
    return _unpack(cl, Z, Y, scenario, controller, plist[0], label, cl.cost.name, model)


def simulate_batch(model: QuadrotorModel, controller: Controller, scenario=None, *, gains=None,
                   params=None, x0=None, cost=None, workers=None, backend="auto",
                   labels=None) -> list:
    """Simulate a batch of closed loops in one compiled call.

    Any of ``gains``, ``params`` and ``x0`` may be a sequence of length
    ``B``; the others are broadcast.

    Parameters
    ----------
    model, controller, scenario
        As :func:`simulate`.
    gains : Gains, dict, sequence of Gains or dicts, or array_like, optional
        One gain set for every run, or one per run: Gains, dicts of gain
        name -> value (replacing those of the controller's gains) or an
        array of shape ``(B, n_gains)`` in ``gains_type.names()`` order.
    params : sequence of QuadrotorParams, optional
        Plant parameters per run (Monte Carlo, mass uncertainty).
    x0 : array_like, shape (B, nx), optional
        Initial states per run.
    cost : Cost or str, optional
    workers : int, optional
        Threads (default: all cores).
    backend : {"auto", "c", "vm"}
    labels : sequence of str, optional

    Returns
    -------
    list of SimulationResult

    Examples
    --------
    >>> import quadctl as qc
    >>> p = qc.QuadrotorParams()
    >>> rs = qc.simulate_batch(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0),
    ...                        params=[p, p.replace(mass=0.55)])
    >>> len(rs)
    2
    """
    scenario = as_scenario(scenario, None, None)
    cl, B, Z0, K, P, PC, S, plist = _prepare(model, controller, scenario, gains, params, x0,
                                             cost, backend)
    if labels is not None and len(labels) != B:
        raise ValueError(f"labels must have {B} entries, got {len(labels)}")
    f = cl.mapped("traj", B, _workers(workers, B))
    N = cl.N
    Z, Y = _call(f, [Z0, K, P, *_tile(B, PC, S)], [(B * (N + 1), cl.nz), (B * (N + 1), cl.ny)])
    out = []
    for b in range(B):
        lab = labels[b] if labels is not None else f"run {b}"
        rows = slice(b * (N + 1), (b + 1) * (N + 1))
        out.append(_unpack(cl, Z[rows], Y[rows],
                           scenario, controller, plist[b % len(plist)], lab, cl.cost.name, model))
    return out


def evaluate_cost(model: QuadrotorModel, controller: Controller, scenario=None, *, gains=None,
                  params=None, x0=None, cost=None, workers=None, backend="auto",
                  specialize: bool = False) -> CostResult:
    """Integrated cost of a batch of closed loops, without keeping trajectories.

    This is the tuning hot path: one compiled call for the whole batch.

    Parameters
    ----------
    model, controller, scenario, gains, params, x0, cost, workers, backend
        As :func:`simulate_batch`.
    specialize : bool
        Build the plant, controller and scenario numbers into the compiled
        code (only the gains and initial states stay inputs): faster per
        step, at the price of one compilation per distinct set of numbers.
        Used by :func:`quadctl.tune`; ignored when the runs' parameters differ.

    Returns
    -------
    CostResult

    Examples
    --------
    >>> import quadctl as qc
    >>> c = qc.evaluate_cost(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0),
    ...                      gains=[qc.PIDGains(), qc.PIDGains.preset("pso")])
    >>> c.cost.shape
    (2,)
    """
    scenario = as_scenario(scenario, None, None)
    cl, B, Z0, K, P, PC, S, plist = _prepare(model, controller, scenario, gains, params, x0,
                                             cost, backend)
    w = _workers(workers, B)
    if specialize and (len(P) == 1 or np.all(P == P[0])):
        f = cl.specialized_final(P[0], PC, S, B, w)
        (ZR,) = _call(f, [Z0, K], [(B, len(cl.final_index))])
    else:
        f = cl.mapped("final", B, w)
        (ZR,) = _call(f, [Z0, K, P, *_tile(B, PC, S)], [(B, len(cl.final_index))])
    ZN = np.full((cl.nz, B), np.nan)
    ZN[cl.final_index] = ZR.T
    nx, nc = cl.nx, cl.nc
    n_ok = np.round(ZN[nx + nc + 2]).astype(int)
    div = n_ok < cl.N
    c = np.where(div, np.inf, ZN[nx + nc])
    return CostResult(cost=c, diverged=div, t_diverged=np.where(div, (n_ok + 1) * cl.dt, np.nan),
                      final_state=ZN[:nx].T.copy())
