"""The run functions: :func:`simulate`, :func:`simulate_batch` and :func:`evaluate_cost`.

Each prepares the numbers of a run (gains, plant parameters, initial
states, the scenario vector), calls the cached :class:`ClosedLoop`'s roll
once for the whole batch, and unpacks the result by the loop's layouts.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

import numpy as np

from .._validate import count
from ..controllers.base import Controller
from ..costs import get_cost
from ..model import _INPUT_NAMES, QUATERNION_NAMES, QuadrotorModel
from ..params import QuadrotorParams
from ..scenarios import Scenario
from ._args import (_check_params_for, as_scenario, believed_params, check_model_controller,
                    gain_matrix, initial_states, param_list, warn_idle_options)
from .closedloop import closed_loop
from .results import CostResult, SimulationResult

__all__ = ["simulate", "simulate_batch", "simulate_scenarios", "evaluate_cost"]


def _design(model, design, controller=None):
    """The parameters the controller is designed with: ``design``, else those of its own
    design model (``model=`` of a derived law), else the simulated model's."""
    if design is None:
        return believed_params(model, controller)
    if not isinstance(design, QuadrotorParams):
        raise TypeError(f"design must be a QuadrotorParams (the parameters the controller "
                        f"believes) or None, got {type(design).__name__}")
    _check_params_for(model, design, "design")
    return design


def _prepare(model, controller, scenario, gains, params, x0, cost, backend, workers=None,
             labels=None, design=None):
    """Check every argument of a run, then get the closed loop and the numbers.

    The checks come first, so a bad argument fails before any expression is
    built or compiled.
    """
    check_model_controller(model, controller)
    cost_obj = None if cost is None else get_cost(cost)
    K = gain_matrix(controller, gains)
    plist = param_list(model, scenario, params)
    design = _design(model, design, controller)
    warn_idle_options(controller, design, stacklevel=4)
    xs = initial_states(model, scenario, x0, plist)
    sizes = {len(K), len(plist), len(xs)} - {1}
    if len(sizes) > 1:
        raise ValueError(f"batch sizes disagree: {len(K)} gain sets, {len(plist)} parameter sets, "
                         f"{len(xs)} initial states (each must be 1 or the same B)")
    B = max(len(K), len(plist), len(xs))
    w = _workers(workers, B)
    labels = _labels(labels, B)
    cl = closed_loop(model, controller, scenario, cost, backend)
    S = cl.scenario_vector(scenario, cl.cost if cost_obj is None else cost_obj)
    Z0 = cl.initial_states(np.stack(xs), S)
    P = np.stack([p.to_vector() for p in plist])
    PC = design.to_vector()
    # every batched input has B rows
    Z0, K, P = (np.ascontiguousarray(np.broadcast_to(a, (B, a.shape[1])) if len(a) == 1 and B > 1
                                     else a) for a in (Z0, K, P))
    return cl, B, Z0, K, P, PC, S, plist, w, labels, design, xs


def _workers(workers, B):
    if workers is None:
        workers = os.cpu_count() or 1
    return min(count(workers, "workers", minimum=1), B)


def _labels(labels, B):
    """``labels`` checked against the batch: ``B`` strings, or ``None``."""
    if labels is None:
        return None
    if isinstance(labels, (str, bytes)):
        raise TypeError(f"labels must be a sequence of {B} str, got the single str {labels!r}")
    try:
        labels = list(labels)
    except TypeError:
        raise TypeError(f"labels must be a sequence of str, got {type(labels).__name__}") from None
    if len(labels) != B:
        raise ValueError(f"labels must have {B} entries (one per run), got {len(labels)}")
    for i, lab in enumerate(labels):
        if not isinstance(lab, str):
            raise TypeError(f"labels[{i}] must be a str, got {type(lab).__name__} {lab!r}")
    return labels


def _good_samples(alive, steps):
    """Number of good samples from the loop's ``alive`` flag and accepted ``steps``.

    A run that was never stopped has ``alive = 1`` and ``N + 1`` good samples;
    a step rejected for its new state (``alive = 0``) leaves samples
    ``0 .. steps``; one rejected for sample ``steps`` itself (its command,
    references, disturbance or vector field not finite; ``alive = -1``)
    leaves ``0 .. steps - 1``.  Works elementwise on arrays.
    """
    steps = np.round(steps).astype(int)
    return np.where(np.asarray(alive) < -0.5, steps, steps + 1)


def _unpack(cl, Z, Y, scenario, controller, params, label, cost_name, model, design, engine,
            x0):
    """Z: (N + 1, nz) rolled states and Y: (N + 1, ny) outputs at each sample; x0 the
    initial state as given (sample 0 of a quaternion model's published states is
    that, not its round trip through the quaternion)."""
    zl, yl = cl.state_layout, cl.output_layout
    N = len(Z) - 1
    n = int(_good_samples(Z[-1, zl.index("alive")], Z[-1, zl.index("step")]))
    # a non-finite output (wrench, rotor speeds: derived from the tested
    # command and state, so a safety net) ends the good samples as well
    if not np.isfinite(Y[:n].sum()):  # one pass; rows only when something is wrong
        bad = ~np.isfinite(Y[:n]).all(axis=1)
        if bad.any():
            n = int(np.argmax(bad))
    diverged = n <= N
    S = Z[:n]  # (n, nz): the columns below are views
    Yv = Y[:n]  # outputs at the good samples (a frozen run repeats its last one)
    dt = scenario.dt
    t = np.arange(n) * dt
    q = float(S[-1, zl.index("q")]) if n else math.nan
    xc = zl.take(S, "xc") if "xc" in zl else np.zeros((n, 0))
    x, quat = zl.take(S, "x"), None
    if model.attitude != "euler":  # the states of eq 3.25 are outputs of the loop
        quat = S[:, [zl.entry(n) for n in QUATERNION_NAMES]]
        x = yl.take(Yv, "state")   # a view of this run's own outputs
        if n:
            x[0] = x0
    return SimulationResult(
        t=t, x=x, xc=xc, u=yl.take(Yv, "u"), wrench=yl.take(Yv, "wrench"),
        omega=yl.take(Yv, "omega"), saturated=yl.take(Yv, "saturated") > 0.5,
        references=yl.take(Yv, "references"), disturbance=yl.take(Yv, "disturbance"),
        cost=math.inf if diverged or not math.isfinite(q) else q,
        diverged=diverged, t_diverged=n * dt if diverged else None,
        state_names=model.state_names, controller_state_names=tuple(controller.state_names),
        input_names=_INPUT_NAMES[controller.output], params=params, label=label,
        scenario=scenario.name, controller=type(controller).__name__, cost_name=cost_name,
        design_params=design, backend=engine, quaternion=quat, control=scenario.control,
        altitude_source=controller.altitude_source, **_sensing(yl, Yv, scenario))


def _sensing(yl, Yv, scenario) -> dict:
    """The measurements, the estimate and the estimator's outputs of a run with sensors."""
    ctl = scenario.control
    if ctl is None or ctl.sensors is None:
        return {}
    meas = {k: yl.take(Yv, f"meas_{k}") for k, _ in ctl.sensors.parts()}
    extra = {b: yl.take(Yv, b) for b, _ in yl.blocks
             if b not in {"u", "wrench", "omega", "saturated", "references", "disturbance",
                          "state", "estimate"} and not b.startswith("meas_")}
    return {"measurements": meas, "estimate": yl.take(Yv, "estimate"), "estimator": extra}


def simulate(model: QuadrotorModel, controller: Controller, scenario=None, t_final=None,
             dt=None, *, gains=None, params=None, design=None, cost=None, backend="auto",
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
        The *plant's* parameters, the airframe that flies (default: the
        scenario's ``params``, else the model's).
    design : QuadrotorParams, optional
        The parameters the *controller* is designed with, what its law
        believes (hover thrust, inertias, motor constants; default: the
        model's).  ``params`` alone is a controller that does not know the
        change; ``params=p, design=p`` one that does, the same run as
        ``simulate(QuadrotorModel(p), controller, scenario)``.  The result
        keeps both (:attr:`~SimulationResult.params`,
        :attr:`~SimulationResult.design_params`) and its repr says where they
        differ.
    cost : Cost or str, optional
        Running cost to integrate (default: the scenario's
        :attr:`~quadctl.scenarios.Scenario.default_cost`: eq 5.1,
        ``"thesis"``, for an attitude or altitude scenario, the tracking cost
        ``"tracking"`` for a scenario that flies somewhere, such as a
        trajectory's).  The result's :attr:`~SimulationResult.cost_name`
        says which.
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

    A plant 100 g lighter than the controller believes, then a controller
    designed for it:

    >>> light = qc.QuadrotorParams().replace(mass=0.55)
    >>> qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=2.0),
    ...             params=light)
    <SimulationResult PID on 'tilt 15 deg': ..., plant differs from design: mass 0.55 kg (design 0.65)>
    >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=2.0),
    ...                 params=light, design=light)
    >>> r.params == r.design_params, r.mismatch
    (True, {})
    """
    scenario = as_scenario(scenario, t_final, dt)
    check_model_controller(model, controller)
    if gains is not None and not isinstance(gains, (controller.gains_type, Mapping)):
        hint = " (one run per gain set: use simulate_batch)" if isinstance(
            gains, (list, tuple, np.ndarray)) else ""
        raise TypeError(f"gains must be a {controller.gains_type.__name__} or a dict of its "
                        f"fields, got {type(gains).__name__}{hint}")
    if params is not None and not isinstance(params, QuadrotorParams):
        hint = (" (simulate runs one parameter set; for several, use simulate_batch)"
                if isinstance(params, (list, tuple)) else "")
        raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}{hint}")
    if not isinstance(label, str):
        raise TypeError(f"label must be a str, got {type(label).__name__} {label!r}")
    cl, B, Z0, K, P, PC, S, plist, _, _, design, xs = _prepare(
        model, controller, scenario, gains, params, None, cost, backend, design=design)
    Z, Y, engine = cl.traj_roll.run(Z0[:1], [K[:1], P[:1], PC, S], scenario.n_steps,
                                    backend=backend)
    return _unpack(cl, Z[0], Y[0], scenario, controller, plist[0], label, cl.cost.name, model,
                   design, engine, xs[0])


def simulate_batch(model: QuadrotorModel, controller: Controller, scenario=None, *, gains=None,
                   params=None, design=None, x0=None, cost=None, workers=None, backend="auto",
                   labels=None) -> list:
    """Simulate a batch of closed loops in one compiled call.

    Any of ``gains``, ``params``, ``x0`` and ``scenario`` may be a sequence
    of length ``B``; the others are broadcast.

    Parameters
    ----------
    model, controller
        As :func:`simulate`.
    scenario : Scenario or sequence of Scenario, optional
        As :func:`simulate`; or one scenario per run, all of one loop
        structure (:meth:`~quadctl.scenarios.Scenario.structure_key`) and
        one number of steps: the same loop at several control rates,
        initial tilts, disturbance sizes or setpoints, in one call.
    gains : Gains, dict, sequence of Gains or dicts, or array_like, optional
        One gain set for every run, or one per run: Gains, dicts of gain
        name -> value (replacing those of the controller's gains) or an
        array of shape ``(B, n_gains)`` in ``gains_type.names()`` order.
    params : sequence of QuadrotorParams, optional
        Plant parameters per run (Monte Carlo, mass uncertainty).
    design : QuadrotorParams, optional
        The parameters the controller is designed with, one set for every
        run (default: the model's); see :func:`simulate`.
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

    One loop at two control rates (the rate is a number of the compiled loop):

    >>> sc = qc.Scenario.tilt(15, t_final=1.0)
    >>> rs = qc.simulate_batch(qc.QuadrotorModel(), qc.PID(),
    ...                        [sc.replace(control=qc.DigitalLoop(r)) for r in (500, 100)])
    >>> [r.control.rate for r in rs]
    [500.0, 100.0]
    """
    if _is_scenario_sequence(scenario):
        return _scenario_batch(model, controller, list(scenario), gains, params, design, x0,
                               cost, workers, backend, labels)
    scenario = as_scenario(scenario, None, None)
    cl, B, Z0, K, P, PC, S, plist, w, labels, design, xs = _prepare(
        model, controller, scenario, gains, params, x0, cost, backend, workers, labels, design)
    Z, Y, engine = cl.traj_roll.run(Z0, [K, P, PC, S], scenario.n_steps, w, backend=backend)
    out = []
    for b in range(B):
        lab = labels[b] if labels is not None else f"run {b}"
        out.append(_unpack(cl, Z[b], Y[b], scenario, controller, plist[b % len(plist)], lab,
                           cl.cost.name, model, design, engine, xs[b % len(xs)]))
    return out


def _is_scenario_sequence(scenario) -> bool:
    return (isinstance(scenario, (list, tuple)) and len(scenario) > 0
            and any(isinstance(v, Scenario) for v in scenario))


def _scenario_inputs(model, controller, scenarios, gains, params, design, x0, cost, workers,
                     backend):
    """The checked numbers of ``B`` runs, each under its own scenario of one loop
    structure and one number of steps: ``(cl, Z0, K, P, PC, S, plists, x0s, design)``
    with one row per run (``plists[b]``, ``x0s[b]`` its plant and initial state)."""
    B = len(scenarios)
    for i, sc in enumerate(scenarios):
        if not isinstance(sc, Scenario):
            raise TypeError(f"scenario[{i}] must be a Scenario (a batch over scenarios takes "
                            f"Scenarios only), got {type(sc).__name__}")
    n = scenarios[0].n_steps
    for i, sc in enumerate(scenarios):
        if sc.n_steps != n:
            raise ValueError(f"scenario[{i}] ({sc.name!r}) has {sc.n_steps} steps, "
                             f"scenario[0] ({scenarios[0].name!r}) {n}: a batch over "
                             f"scenarios needs one number of steps (t_final / dt)")
    rows = []   # per scenario: its closed loop, batch size and numbers, by name
    for i, sc in enumerate(scenarios):
        cl, b, z0, k, p, pc, s, plist, _, _, dsg, xs = _prepare(
            model, controller, sc, gains, params, x0, cost, backend, workers, None, design)
        if b not in (1, B):
            raise ValueError(f"batch sizes disagree: {B} scenarios but {b} runs from "
                             f"gains, params or x0 (each must be 1 or {B})")
        if rows and cl.traj_roll is not rows[0]["cl"].traj_roll:
            raise ValueError(f"scenario[{i}] ({sc.name!r}) needs another closed loop than "
                             f"scenario[0] ({scenarios[0].name!r}): their structures differ "
                             f"(Scenario.structure_key: which references move, the "
                             f"disturbances, the control loop's buffers and sensors); "
                             f"simulate them in separate calls")
        rows.append(dict(cl=cl, z0=z0, k=k, p=p, pc=pc, s=np.ravel(s), plist=plist, xs=xs,
                         design=dsg))

    def run_row(i, name):   # run i's entry of a per-scenario batch (of 1 or of B)
        a = rows[i][name]
        return a[i if len(a) > 1 else 0]

    Z0, K, P, plists, x0s = ([run_row(i, n) for i in range(B)]
                             for n in ("z0", "k", "p", "plist", "xs"))
    first = rows[0]
    return (first["cl"], np.stack(Z0), np.stack(K), np.stack(P), first["pc"],
            np.stack([r["s"] for r in rows]), plists, x0s, first["design"])


def _scenario_batch(model, controller, scenarios, gains, params, design, x0, cost, workers,
                    backend, labels):
    """:func:`simulate_batch` over ``B`` scenarios of one loop structure: each run its
    own scenario's numbers (references, disturbances, control rate, dt...), one call."""
    cl, Z0, K, P, PC, S, plists, x0s, design = _scenario_inputs(
        model, controller, scenarios, gains, params, design, x0, cost, workers, backend)
    B = len(scenarios)
    labels = _labels(labels, B)
    Z, Y, engine = cl.traj_roll.run(Z0, [K, P, PC, S], scenarios[0].n_steps,
                                    _workers(workers, B), backend=backend)
    return [_unpack(cl, Z[i], Y[i], sc, controller, plists[i],
                    labels[i] if labels is not None else f"run {i}", cl.cost.name, model,
                    design, engine, x0s[i]) for i, sc in enumerate(scenarios)]


def simulate_scenarios(model: QuadrotorModel, controller: Controller, scenarios, *,
                       labels=None, shared_steps=None, workers: int = 1,
                       backend="auto") -> list:
    """:func:`simulate_batch` over scenarios of one loop structure, whose runs may
    share their first steps.

    Parameters
    ----------
    model, controller
        As :func:`simulate`.
    scenarios : sequence of Scenario
        Of one structure (:meth:`~quadctl.scenarios.Scenario.structure_key`)
        and one number of steps.
    labels : sequence of str, optional
    shared_steps : sequence of int, optional
        One per scenario (the first's 0): the caller's statement that the run
        of scenario ``b`` is that of the first scenario for its first
        ``shared_steps[b]`` steps (as when they differ only in disturbances
        that start later).  Those steps are then taken once, in the first
        scenario's run, and scenario ``b``'s run goes on from its state there
        (the loop's time is in its state, so the continued run is the one a
        whole run gives).  Default: every run from its start (then this is
        ``simulate_batch(model, controller, scenarios)``).
    workers : int
        Threads (default 1).
    backend : {"auto", "c", "vm"}

    Returns
    -------
    list of SimulationResult

    Examples
    --------
    >>> import quadctl as qc
    >>> scs = [qc.Scenario.tilt(15, t_final=1.0), qc.Scenario.tilt(30, t_final=1.0)]
    >>> [r.scenario for r in simulate_scenarios(qc.QuadrotorModel(), qc.PID(), scs)]
    ['tilt 15 deg', 'tilt 30 deg']
    """
    scenarios = [as_scenario(sc) for sc in scenarios]
    if not scenarios:
        return []
    B = len(scenarios)
    labels = _labels(labels, B) or [""] * B
    cl, z0, K, P, PC, S, plists, x0s, design = _scenario_inputs(
        model, controller, scenarios, None, None, None, None, None, workers, backend)
    N, threads = scenarios[0].n_steps, max(1, int(workers))
    shared = [0] * B if shared_steps is None else [int(k) for k in shared_steps]
    if len(shared) != B or shared[0] != 0 or any(not 0 <= k < N for k in shared):
        raise ValueError(f"shared_steps must have {B} entries in [0, {N}), the first 0; "
                         f"got {shared_steps!r}")
    Z, Y = [None] * B, [None] * B
    engine = None
    for k in sorted(set(shared)):
        bs = [b for b in range(B) if shared[b] == k]
        if k == 0:
            start = z0[bs]
        else:
            lay = cl.state_layout
            z_first = Z[0][k]
            if z_first[lay.index("alive")] != 1 or z_first[lay.index("step")] != k:
                start = z0[bs]   # the first run ended: no prefix
                k = 0
            else:
                start = np.repeat(z_first[None, :], len(bs), axis=0)
        Zk, Yk, engine = cl.traj_roll.run(start, [K[:1], P[bs], PC, S[bs]], N - k, threads,
                                          backend=backend)
        for i, b in enumerate(bs):
            if k == 0:
                Z[b], Y[b] = Zk[i], Yk[i]
            else:
                Z[b] = np.concatenate([Z[0][:k], Zk[i]])
                Y[b] = np.concatenate([Y[0][:k], Yk[i]])
    return [_unpack(cl, Z[b], Y[b], sc, controller, plists[b], labels[b], cl.cost.name, model,
                    design, engine, x0s[b]) for b, sc in enumerate(scenarios)]


def evaluate_cost(model: QuadrotorModel, controller: Controller, scenario=None, *, gains=None,
                  params=None, design=None, x0=None, cost=None, workers=None, backend="auto",
                  specialize: bool = False, stop_above=None) -> CostResult:
    """Integrated cost of a batch of closed loops, without keeping trajectories.

    This is the tuning hot path: one compiled call for the whole batch.

    Parameters
    ----------
    model, controller, scenario, gains, params, design, x0, cost, workers, backend
        As :func:`simulate_batch`.
    specialize : bool
        Build the plant, controller and scenario numbers into the compiled
        code (only the gains and initial states stay inputs): faster per
        step, at the price of one compilation per distinct set of numbers
        (:meth:`ClosedLoop.specialized_roll`).  Used by
        :func:`quadctl.tune`; ignored when the runs' parameters differ.
        Either way, compiled runs are rolled four at a time in SIMD lanes.
    stop_above : array_like, shape (B,), optional
        Permission to stop early: run ``i`` may
        stop once its running cost is above ``stop_above[i]``, and its cost
        is then reported as the running cost at the stop, a lower bound of
        the full run's cost that is already above ``stop_above[i]`` (every
        cost's integrand is non-negative, so the running cost never
        decreases).  Runs whose cost ends at or below their bound are
        computed exactly as without it, bit for bit.  For searches that
        only ask "is this run better than ``stop_above[i]``?", such as a
        particle swarm's personal-best rule.  ``inf`` (or NaN) never stops
        a run.  The check happens after every step in the compiled loop and
        every :data:`~quadctl.simulation.rolls.CHUNK` steps on CasADi's VM;
        a stopped run is not diverged, its ``final_state`` is the state at
        the stop.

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
    if not isinstance(specialize, (bool, np.bool_)):
        raise TypeError(f"specialize must be a bool, got {type(specialize).__name__} "
                        f"{specialize!r}")
    cl, B, Z0, K, P, PC, S, plist, w, _, _, _ = _prepare(model, controller, scenario, gains, params,
                                                      x0, cost, backend, workers, design=design)
    if stop_above is not None:
        stop_above = np.asarray(stop_above, dtype=float)
        if stop_above.shape != (B,):
            raise ValueError(f"stop_above must have shape ({B},) (one bound per run), got "
                             f"shape {stop_above.shape}")
        if not np.isfinite(stop_above).any():
            stop_above = None
    same_p = len(P) == 1 or np.all(P == P[0])
    N = scenario.n_steps
    if specialize and same_p:
        roll = cl.specialized_roll(P[0], PC, S)
        consts = [K]
    else:
        roll = cl.cost_roll
        consts = [K, P, PC, S]
    pos = cl.cost_positions()
    ZR, status, _, engine = roll.run(Z0[:, pos], consts, N, w, stop_above=stop_above,
                                     backend=backend)
    stopped = status == 1
    lay = cl.cost_layout
    n = _good_samples(ZR[:, lay.index("alive")], ZR[:, lay.index("step")])
    div = (n <= N) & ~stopped
    q = ZR[:, lay.index("q")]
    c = np.where(div | ~np.isfinite(q), np.inf, q)
    final = np.full((B, model.n_integrated), np.nan)
    kept = lay.entries("x")
    final[:, [model.integrated_state_names.index(e) for e in kept]] = lay.take(ZR, "x")
    final = model.to_published(final)
    return CostResult(cost=c, diverged=div, t_diverged=np.where(div, n * scenario.dt, np.nan),
                      final_state=final, backend=engine)
