"""Spec-driven PID tuning, in the spirit of MATLAB's ``pidtune``.

:func:`pidtune` asks for what a control engineer specifies -- a phase
margin, a crossover frequency, an overshoot, a settling time, a rotor-speed
limit -- and searches the PID gains of the chosen loops for the best
response that meets them all:

* the **frequency-domain specs** (``phase_margin``, ``crossover``) are
  measured on the hover linearization: the loop ``L = C G`` with
  ``C`` = :func:`quadctl.loop.pid_tf` and ``G`` =
  :func:`quadctl.linearization.channel_tf`; the loop must also be closed-loop
  stable.  During the search they are evaluated on a frequency grid for the
  whole swarm at once; the result is measured again with python-control
  (:func:`quadctl.loop.loop_margins`, i.e. ``control.stability_margins``),
  and those are the numbers reported;
* the **time-domain specs** (``overshoot``, ``settling_time``, and the rotor
  limit ``omega_max`` or ``thrust_to_weight``) are measured on the
  *nonlinear* model: :func:`quadctl.stepinfo` of the tuned channels in a
  recovery (by default each tuned channel starts 15 degrees off -- 1 m for
  altitude -- and returns to its reference: the thesis's scenario, one
  channel at a time), and the largest rotor speed of that run;
* the **objective** among the gains that meet every spec is the ITAE of that
  recovery (fast, well damped);
* constraints are handled **feasibility first**: a candidate that misses a
  spec ranks behind every candidate that meets all of them, and among the
  infeasible ones the smaller total (normalized) violation ranks first, so
  the search walks towards the feasible set and, if it is empty, ends at
  the point that misses least.  Candidates outside the fixed-step RK4's valid
  region (:func:`quadctl.tuning.rk4_ratio`) are rejected.

The search is the generic tuner's optimizer (APSO by default; any ``method``
of :func:`quadctl.tune`).  The result, a :class:`PIDTuneResult`, says for
every spec its target, what was achieved and whether it is met -- a missed
spec with the closest the search got (the achieved value of the returned
gains) and by how much it misses.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import _validate as _v
from . import channels as _chan
from .controllers.pid import PID, PIDGains
from .costs import get_cost
from .model import QuadrotorModel
from .optimize._common import STATUS_INTERRUPTED as _STATUS_INTERRUPTED
from .scenarios import Scenario
from .simulation import simulate, simulate_batch
from .tables import Table
from .tuning import RK4_SAFETY, GainSpace, _method, _RK4Check

__all__ = ["pidtune", "PIDTuneResult", "SpecResult"]

_BIG = 1e6  # every infeasible candidate ranks behind every feasible one (objective < _BIG)
_TUNED = ("kp", "ki", "kd")
_LOOPS = tuple(c.name for c in _chan.channels(_chan.ATTITUDE_ALTITUDE))
_DEFAULT_BOUNDS = {"kp": (1e-2, 1e2), "ki": (1e-3, 1e2), "kd": (1e-3, 1e2)}
_ANGLE_OFFSET = math.radians(15.0)
_ALTITUDE_OFFSET = 1.0


@dataclass(frozen=True)
class SpecResult:
    """One spec of a :func:`pidtune` result.

    Attributes
    ----------
    spec : str
        ``"phase_margin"``, ``"crossover"``, ``"overshoot"``,
        ``"settling_time"`` or ``"omega_max"``.
    channel : str
        The loop (``"roll"`` ...) or ``"all"`` (the rotor limit).
    kind : str
        ``">="``, ``"<="`` or ``"~"`` (within ``tolerance`` of the target).
    target : float
        The asked-for value, in ``unit``.
    achieved : float
        The value of the returned gains (python-control's margins, the
        nonlinear run's stepinfo, the largest rotor speed).
    unit : str
    met : bool
    miss : float
        By how much it misses, in ``unit`` (0 when met): how far
        ``achieved`` lies outside the admitted range.
    tolerance : float
        Relative tolerance of a ``"~"`` spec (0 otherwise).
    """

    spec: str
    channel: str
    kind: str
    target: float
    achieved: float
    unit: str
    met: bool
    miss: float
    tolerance: float = 0.0

    def describe(self) -> str:
        """One sentence: the spec, the achieved value, met or missed by how much."""
        tgt = (f"{self.target:.4g} {self.unit} +- {100 * self.tolerance:g} %" if self.kind == "~"
               else f"{self.kind} {self.target:.4g} {self.unit}")
        if self.met:
            return f"{self.channel} {self.spec} {tgt}: met ({self.achieved:.4g} {self.unit})"
        if not math.isfinite(self.achieved):
            why = {"settling_time": "not settled within the run",
                   "overshoot": "the channel never moved in the recovery, so nothing was "
                                "measured"}.get(self.spec, "none")
            if self.spec == "overshoot" and self.achieved == math.inf:
                why = "the recovery diverged"
            return f"{self.channel} {self.spec} {tgt}: MISSED (achieved {self.achieved}: {why})"
        return (f"{self.channel} {self.spec} {tgt}: MISSED, closest {self.achieved:.4g} "
                f"{self.unit} (misses by {self.miss:.3g} {self.unit})")


@dataclass(frozen=True, repr=False)
class PIDTuneResult:
    """What :func:`pidtune` returns.

    Attributes
    ----------
    pid : PID
        The controller with the tuned gains (the others unchanged).
    channels : tuple of str
        The tuned loops.
    specs : tuple of SpecResult
        Every spec asked for, with target, achieved value and met/missed.
    loop_report : LoopReport
        :func:`quadctl.loop_report` of the tuned loops (python-control's
        margins, crossovers, bandwidth).
    response : SimulationResult
        The nonlinear recovery the time-domain specs were measured on.
    stepinfo : dict
        Channel state (``"phi"`` ...) -> :class:`~quadctl.StepInfo` of that run.
    objective : float
        ITAE of the recovery (summed over the tuned channels).
    integrator : dict
        The integrator check of the returned gains, as
        :attr:`quadctl.TuningResult.integrator`.
    optimizer_result : scipy.optimize.OptimizeResult
    method : str
    wall_time : float
        Search time [s].
    n_simulations : int
    scenario : Scenario
        The time-domain experiment.
    space : GainSpace
        The tuned gains and their (log-scale) bounds.
    on_bounds : tuple of (str, str)
        Tuned gains on a bound of the search (``"low"``/``"high"``, within
        0.1 % of the log-scale width), as :attr:`quadctl.TuningResult.on_bounds`;
        the table's notes list them (an integral gain on its lower bound
        means the specs did not need integral action).
    interrupted : bool
        The search was stopped by Ctrl-C (``KeyboardInterrupt``): the gains
        are the best found before, not the result of the full search; repr,
        table and :attr:`met` say so.
    feasible : bool
        Some candidate was acceptable (a finite objective and gains valid
        for the integrator).  ``False``: every candidate was rejected, the
        gains returned are not a tuning result, and :attr:`met` is false.
    """

    pid: PID
    channels: tuple
    specs: tuple
    loop_report: object
    response: object
    stepinfo: dict
    objective: float
    integrator: dict
    optimizer_result: object
    method: str
    wall_time: float
    n_simulations: int
    scenario: Scenario = None
    space: GainSpace = field(default=None)
    on_bounds: tuple = ()
    interrupted: bool = False
    feasible: bool = True

    @property
    def gains(self) -> PIDGains:
        """The tuned PID's gains."""
        return self.pid.gains

    @property
    def met(self) -> bool:
        """Whether every spec is met, by a feasible candidate whose recovery did not
        diverge, in a search that ran to its end."""
        return (all(s.met for s in self.specs) and self.feasible and not self.interrupted
                and not getattr(self.response, "diverged", False))

    def _verdict(self, short: bool = False) -> str:
        head = ""
        if self.interrupted:
            head = "INTERRUPTED (best so far): "
        if not self.feasible:
            return head + ("no feasible candidate: every candidate was rejected (a "
                           "diverging recovery, a non-finite objective or gains outside the "
                           "integrator's stability region): widen or move the bounds")
        if getattr(self.response, "diverged", False):
            return head + f"the recovery diverged at t = {self.response.t_diverged:.3g} s"
        if all(s.met for s in self.specs):
            return head + "all specs met"
        if short:
            return head + f"{len(self.missed)} spec(s) missed"
        return head + "MISSED: " + "; ".join(s.describe() for s in self.missed)

    @property
    def missed(self) -> tuple:
        """The specs that are not met."""
        return tuple(s for s in self.specs if not s.met)

    def table(self) -> Table:
        """Every spec: channel, target, achieved, met or missed (and by how much).

        Returns
        -------
        Table
        """
        rows = []
        for s in self.specs:
            tgt = (f"{s.target:.4g} +- {100 * s.tolerance:g} %" if s.kind == "~"
                   else f"{s.kind} {s.target:.4g}")
            rows.append([s.channel, s.spec, s.unit, tgt, s.achieved,
                         "met" if s.met else f"MISSED by {s.miss:.3g}"])
        g = ", ".join(f"{n}={getattr(self.gains, n):.4g}" for n in self.space.names)
        notes = [f"gains: {g}"]
        verdict = self._verdict(short=True)
        if self.on_bounds:
            notes.append("on a bound of the search: " + ", ".join(
                f"{n} ({w})" for n, w in self.on_bounds))
        if self.integrator:
            notes.append(f"integrator check: RK4 ratio {self.integrator['rho']:.3g} (limit "
                         f"{RK4_SAFETY:g}: {'valid' if self.integrator['valid'] else 'OUTSIDE'})")
        notes.append("margins: python-control on the hover linearization; overshoot, settling "
                     "time, rotor speed: the nonlinear recovery (stepinfo)")
        return Table(["channel", "spec", "unit", "target", "achieved", "result"], rows,
                     fmt=[None, None, None, None, ".4g", None],
                     caption=f"pidtune ({self.method}): {verdict}", notes=notes)

    def __repr__(self):
        g = ", ".join(f"{n}={getattr(self.gains, n):.4g}" for n in self.space.names)
        return f"<PIDTuneResult {'/'.join(self.channels)}: {self._verdict()}; {g}>"

    def _repr_html_(self):
        return self.table().to_html()


# ----------------------------------------------------------------------------
# frequency-domain metrics of a swarm on a grid
# ----------------------------------------------------------------------------
def _poly(tf):
    return (np.atleast_1d(np.asarray(tf.num[0][0], dtype=float)),
            np.atleast_1d(np.asarray(tf.den[0][0], dtype=float)))


def _freq_metrics(kp, ki, kd, N, gnum, gden, w):
    """(phase margin [deg], gain crossover [rad/s], closed-loop stable) per candidate,
    on the grid ``w``: the minimum phase margin over the gain crossovers (as
    python-control's ``stability_margins``)."""
    s = 1j * w[None, :]
    kp, ki, kd = (np.asarray(v, dtype=float)[:, None] for v in (kp, ki, kd))
    Cd = kd * s if N is None else kd * s * N / (s + N)
    L = (kp + ki / s + Cd) * (np.polyval(gnum, s) / np.polyval(gden, s))
    mag = np.log(np.abs(L))
    ph = np.unwrap(np.angle(L), axis=1)
    n = kp.shape[0]
    pm, wc = np.full(n, np.inf), np.full(n, np.nan)
    sign = np.sign(mag)
    for b in range(n):
        idx = np.flatnonzero(sign[b, :-1] * sign[b, 1:] < 0)
        best = np.inf
        for i in idx:
            f = mag[b, i] / (mag[b, i] - mag[b, i + 1])
            phase = math.degrees(ph[b, i] + f * (ph[b, i + 1] - ph[b, i]))
            m = (phase + 180.0) % 360.0
            m = m - 360.0 if m > 180.0 else m
            if m < best:
                best = m
                wc[b] = math.exp(math.log(w[i]) + f * (math.log(w[i + 1]) - math.log(w[i])))
        pm[b] = best
    # closed-loop stability: roots of den_C den_G + num_C num_G
    stable = np.zeros(n, dtype=bool)
    for b in range(n):
        if N is None:
            cn, cd = [kd[b, 0], kp[b, 0], ki[b, 0]], [1.0, 0.0]
        else:
            cn = [kp[b, 0] + kd[b, 0] * N, kp[b, 0] * N + ki[b, 0], ki[b, 0] * N]
            cd = [1.0, N, 0.0]
        char = np.polyadd(np.polymul(cd, gden), np.polymul(cn, gnum))
        r = np.roots(np.trim_zeros(char, "f"))
        stable[b] = bool(np.all(np.isfinite(r)) and np.all(r.real < 0))
    return pm, wc, stable


def _scenario(channels, t_final, dt):
    x0, refs = {}, {}
    for c in _chan.channels(_LOOPS):
        if c.name in channels:
            x0[c.state] = _ALTITUDE_OFFSET + 3.0 if c.name == "altitude" else _ANGLE_OFFSET
            refs[c.state] = 4.0 if c.name == "altitude" else 0.0
    refs.setdefault("z", 4.0)
    x0.setdefault("z", 4.0)
    return Scenario(x0=x0, references=refs, t_final=t_final, dt=dt,
                    name="pidtune recovery (" + ", ".join(channels) + ")")


def pidtune(model=None, channels="roll", *, phase_margin=None, crossover=None,
            crossover_tol: float = 0.1, overshoot=None, settling_time=None, omega_max=None,
            thrust_to_weight=None, pid=None, bounds=None, scenario=None, t_final: float = 3.0,
            method="apso", popsize: int = 20, maxiter: int = 30, rng=None, workers=None,
            **options) -> PIDTuneResult:
    """Tune PID loops to specs (phase margin, crossover, overshoot, settling time, rotor limit).

    Parameters
    ----------
    model : QuadrotorModel, optional
        Wrench-level model (default ``QuadrotorModel()``): linearized at
        hover for the margins, simulated for the time-domain specs.
    channels : str or sequence of str
        Loops to tune: ``"roll"``, ``"pitch"``, ``"yaw"``, ``"altitude"``
        (or aliases); each gets its ``kp``, ``ki``, ``kd`` tuned.
    phase_margin : float, optional
        Smallest admitted phase margin [deg] of every tuned loop.
    crossover : float, optional
        Gain-crossover frequency [rad/s] (MATLAB's ``wc``), met within
        ``crossover_tol`` (relative, default 10 %).
    crossover_tol : float
        Relative tolerance of the crossover spec: met when
        ``wc / (1 + tol) <= wc_achieved <= wc (1 + tol)``.
    overshoot : float, optional
        Largest admitted overshoot [%] of the nonlinear recovery of every
        tuned channel.
    settling_time : float, optional
        Largest admitted 2 % settling time [s] of that recovery (it must
        settle within the horizon ``t_final``).
    omega_max : float, optional
        Largest admitted rotor speed [rad/s] in that recovery.
    thrust_to_weight : float, optional
        The rotor limit as a thrust-to-weight ratio: ``omega_max =
        sqrt(thrust_to_weight m g / (4 Kf))`` (give one of the two).
    pid : PID, optional
        Start controller: the derivative filter and the gains of the loops
        not tuned (default ``PID()``).
    bounds : dict, optional
        ``"kp"``, ``"ki"``, ``"kd"`` -> ``(low, high)`` [positive; searched on
        a log scale] for every tuned loop, or full gain names
        (``"roll_kp"``) -> ``(low, high)``.  Default ``kp`` in (0.01, 100),
        ``ki`` and ``kd`` in (0.001, 100).
    scenario : Scenario, optional
        The time-domain experiment (default: each tuned channel recovers
        from 15 degrees, altitude from 1 m below its 4 m reference, the others
        hold; horizon ``t_final``).
    t_final : float
        Horizon [s] of the default scenario.
    method : str or callable
        Optimizer, as in :func:`quadctl.tune`.
    popsize, maxiter : int
        Swarm size and iterations.
    rng : int or numpy.random.Generator, optional
        Seed (same seed, same result).
    workers : int, optional
        Threads for the batch simulations.
    **options
        Passed to the optimizer (``callback`` included: a Ctrl-C, or a
        callback that raises ``KeyboardInterrupt``, ends the search with
        :attr:`PIDTuneResult.interrupted` set and the best gains so far).

    Returns
    -------
    PIDTuneResult
        Its :meth:`~PIDTuneResult.table` lists every spec met or missed.

    Warns
    -----
    RuntimeWarning
        When a spec is missed (naming it and by how much).

    Raises
    ------
    ValueError, TypeError
        Bad arguments (naming the argument), or no spec at all.

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.pidtuning import pidtune
    >>> res = pidtune(qc.QuadrotorModel(), "roll", phase_margin=60, overshoot=5,
    ...               popsize=8, maxiter=4, rng=0)
    >>> [s.spec for s in res.specs]
    ['phase_margin', 'overshoot']
    >>> type(res.pid).__name__, res.table().header[:4]
    ('PID', ('channel', 'spec', 'unit', 'target'))
    """
    model = QuadrotorModel() if model is None else model
    if not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel or None, got {type(model).__name__}")
    if model.actuation != "wrench":
        raise ValueError(f"model must be wrench-level for pidtune, got actuation="
                         f"{model.actuation!r}")
    try:
        chs = tuple(c.name for c in _chan.channels(
            [channels] if isinstance(channels, str) else channels, allowed=_LOOPS))
    except (TypeError, ValueError) as e:
        raise ValueError(f"channels: {e}") from None
    if not chs:
        raise ValueError("channels must name at least one loop")
    pid = PID() if pid is None else pid
    if not isinstance(pid, PID):
        raise TypeError(f"pid must be a quadctl PID or None, got {type(pid).__name__}")
    specs_in = {}
    if phase_margin is not None:
        specs_in["phase_margin"] = _v.real(phase_margin, "phase_margin", minimum=0.0,
                                           maximum=180.0, strict=True)
    if crossover is not None:
        specs_in["crossover"] = _v.positive(crossover, "crossover")
    crossover_tol = _v.positive(crossover_tol, "crossover_tol")
    if overshoot is not None:
        specs_in["overshoot"] = _v.nonnegative(overshoot, "overshoot")
    if settling_time is not None:
        specs_in["settling_time"] = _v.positive(settling_time, "settling_time")
    if omega_max is not None and thrust_to_weight is not None:
        raise ValueError("give omega_max or thrust_to_weight, not both")
    p = model.params
    if thrust_to_weight is not None:
        tw = _v.positive(thrust_to_weight, "thrust_to_weight")
        omega_max = math.sqrt(tw * p.mass * p.g / (4.0 * p.Kf))
    if omega_max is not None:
        specs_in["omega_max"] = _v.positive(omega_max, "omega_max")
    if not specs_in:
        raise ValueError("pidtune needs at least one spec: phase_margin, crossover, overshoot, "
                         "settling_time, omega_max or thrust_to_weight")
    popsize = _v.count(popsize, "popsize", minimum=2)
    maxiter = _v.count(maxiter, "maxiter", minimum=1)
    t_final = _v.positive(t_final, "t_final")
    if scenario is None:
        scenario = _scenario(chs, t_final, 1e-3)
    elif not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario or None, got {type(scenario).__name__}")
    space = GainSpace(_space(chs, bounds))
    mname, opt = _method(method)

    from .linearization import channel_tf
    from .loop import loop_margins, loop_report, pid_tf

    names = PIDGains.names()
    cols = [names.index(n) for n in space.names]
    base = pid.gains.to_vector()
    N = pid.derivative_filter
    # the plant as the gains see it: the loop output's conversion to U included
    plants = {c: _poly(channel_tf(model, c) * pid.input_gain(c, p)) for c in chs}
    w = np.logspace(-3, 4, 1400)
    check = _RK4Check(model, pid, scenario)
    itae = get_cost("itae")
    states = {c: _chan.channel(c).state for c in chs}
    omega_keys = tuple(f"Omega{i}_actual" for i in range(1, 5))
    n_sims = [0]

    def violations(G, results):
        """(objective, normalized total violation, per-spec achieved) per candidate."""
        B = len(G)
        viol = np.zeros(B)
        ach = {}
        for c in chs:
            kp, ki, kd = (G[:, names.index(f"{c}_{t}")] for t in _TUNED)
            if "phase_margin" in specs_in or "crossover" in specs_in:
                pm, wc, stable = _freq_metrics(kp, ki, kd, N, *plants[c], w)
                viol += np.where(stable, 0.0, 10.0)
                if "phase_margin" in specs_in:
                    t = specs_in["phase_margin"]
                    viol += np.where(np.isfinite(pm), np.maximum(0.0, (t - pm) / t), 10.0)
                    ach[(c, "phase_margin")] = pm
                if "crossover" in specs_in:
                    t = specs_in["crossover"]
                    e = np.abs(np.log(wc / t)) - math.log1p(crossover_tol)
                    viol += np.where(np.isfinite(e), np.maximum(0.0, e), 10.0)
                    ach[(c, "crossover")] = wc
        obj = np.full(B, np.inf)
        if results is not None:
            for b, r in enumerate(results):
                if r.diverged:
                    continue
                obj[b] = float(r.cost)
                for c in chs:
                    si = r.stepinfo(states[c])
                    if "overshoot" in specs_in:
                        t, v = specs_in["overshoot"], float(si.Overshoot)
                        # NaN: the channel did not move, nothing measured: not met
                        viol[b] += max(0.0, (v - t) / max(t, 1.0)) if math.isfinite(v) else 1.0
                        ach.setdefault((c, "overshoot"), np.full(B, np.nan))[b] = v
                    if "settling_time" in specs_in:
                        t, v = specs_in["settling_time"], float(si.SettlingTime)
                        if not math.isfinite(v):  # not settled: worse than any settled run
                            change = abs(si.yfinal - si.yinit)
                            e = abs(float(si.SteadyStateError)) / change if change > 0 else 1.0
                            v_eff = r.t[-1] * (1.0 + (e if math.isfinite(e) else 1.0))
                        else:
                            v_eff = v
                        viol[b] += max(0.0, (v_eff - t) / t)
                        ach.setdefault((c, "settling_time"), np.full(B, np.nan))[b] = v
                if "omega_max" in specs_in:
                    v = max(float(np.max(r[k])) for k in omega_keys)
                    viol[b] += max(0.0, (v - specs_in["omega_max"]) / specs_in["omega_max"])
                    ach.setdefault(("all", "omega_max"), np.full(B, np.nan))[b] = v
        return obj, viol, ach

    best = {"f": math.inf, "x": None}   # the best acceptable candidate seen

    def fitness(X):
        X = np.atleast_2d(X)
        G = np.tile(base, (X.shape[0], 1))
        G[:, cols] = space.to_gains(X)
        results = simulate_batch(model, pid, scenario, gains=G, cost=itae, workers=workers)
        n_sims[0] += len(G)
        obj, viol, _ = violations(G, results)
        rho = check(G)
        f = np.where(viol > 0, _BIG * (1.0 + viol), obj)
        f[~(rho <= RK4_SAFETY) | ~np.isfinite(obj)] = np.inf
        i = int(np.argmin(f))
        if f[i] < best["f"]:
            best["f"], best["x"] = float(f[i]), np.array(X[i], dtype=float)
        return f

    t0 = time.perf_counter()
    interrupted, res = False, None
    callback = options.pop("callback", None)
    try:
        res = opt(fitness, space.optimizer_bounds(), popsize=popsize, maxiter=maxiter, rng=rng,
                  callback=callback, vectorized=True, **options)
    except KeyboardInterrupt:  # an optimizer that does not catch it itself
        interrupted = True
    wall = time.perf_counter() - t0
    interrupted = interrupted or getattr(res, "status", None) == _STATUS_INTERRUPTED
    feasible = best["x"] is not None
    if interrupted:
        if not feasible:
            raise KeyboardInterrupt(f"pidtune ({mname}) was interrupted before any candidate "
                                    f"was acceptable ({n_sims[0]} simulations done): no gains "
                                    "to return")
        warnings.warn(f"pidtune ({mname}) was interrupted (Ctrl-C) after {n_sims[0]} "
                      "simulations: returning the best gains so far; PIDTuneResult.interrupted "
                      "is True", RuntimeWarning, stacklevel=2)
        if res is None:
            from scipy.optimize import OptimizeResult

            res = OptimizeResult(x=best["x"].copy(), fun=best["f"], success=False,
                                 status=_STATUS_INTERRUPTED, message="interrupted",
                                 nfev=n_sims[0])
    x = np.asarray(best["x"] if feasible else res.x, dtype=float)
    gvec = base.copy()
    gvec[cols] = space.to_gains(x[None, :])[0]
    gains = PIDGains.from_vector(gvec)
    tuned = pid.with_gains(gains)
    r0 = simulate(model, tuned, scenario, cost=itae, label=f"pidtune {mname}")
    _, _, ach = violations(gvec[None, :], [r0])
    rho, hl = (float(v[0]) for v in check(gvec[None, :], h_lambda=True))
    report = loop_report(tuned, model, chs)
    specs = []
    for c in chs:
        m = loop_margins(pid_tf(tuned, c, params=p) * channel_tf(model, c))
        for spec, t in specs_in.items():
            if spec == "omega_max":
                continue
            if spec == "phase_margin":
                a = float(m.phase_margin) if m.closed_loop_stable else -math.inf
                miss = max(0.0, t - a)
                specs.append(SpecResult(spec, c, ">=", t, a, "deg", miss == 0.0, miss))
            elif spec == "crossover":
                a = float(m.gain_crossover)
                lo, hi = t / (1 + crossover_tol), t * (1 + crossover_tol)
                miss = max(0.0, lo - a, a - hi) if math.isfinite(a) else math.inf
                specs.append(SpecResult(spec, c, "~", t, a, "rad/s", miss == 0.0, miss,
                                        crossover_tol))
            elif spec == "overshoot":
                a = float(ach[(c, spec)][0]) if not r0.diverged else math.inf
                # NaN: the channel never moved, so no overshoot was measured, none met
                miss = max(0.0, a - t) if math.isfinite(a) else math.inf
                specs.append(SpecResult(spec, c, "<=", t, a, "%", miss == 0.0, miss))
            elif spec == "settling_time":
                a = float(ach[(c, spec)][0]) if not r0.diverged else math.nan
                miss = max(0.0, a - t) if math.isfinite(a) else math.inf
                specs.append(SpecResult(spec, c, "<=", t, a, "s", miss == 0.0, miss))
    if "omega_max" in specs_in:
        t = specs_in["omega_max"]
        a = float(ach[("all", "omega_max")][0]) if not r0.diverged else math.inf
        miss = max(0.0, a - t)
        specs.append(SpecResult("omega_max", "all", "<=", t, a, "rad/s", miss == 0.0, miss))
    lo_hi = np.array(space.optimizer_bounds())
    tol = 1e-3 * (lo_hi[:, 1] - lo_hi[:, 0])
    on_bounds = tuple((n, "low" if x[j] - lo_hi[j, 0] <= tol[j] else "high")
                      for j, n in enumerate(space.names)
                      if x[j] - lo_hi[j, 0] <= tol[j] or lo_hi[j, 1] - x[j] <= tol[j])
    out = PIDTuneResult(
        pid=tuned, channels=chs, specs=tuple(specs), loop_report=report, response=r0,
        stepinfo={states[c]: r0.stepinfo(states[c]) for c in chs}, objective=float(r0.cost),
        integrator={"check": "reject", "rho": rho, "h_lambda": hl,
                    "valid": bool(rho <= RK4_SAFETY)},
        optimizer_result=res, method=mname, wall_time=wall, n_simulations=n_sims[0],
        scenario=scenario, space=space, on_bounds=on_bounds, interrupted=interrupted,
        feasible=feasible)
    if not out.met and not interrupted:
        warnings.warn(f"pidtune: {out._verdict()}", RuntimeWarning, stacklevel=2)
    return out


def _space(chs, bounds) -> dict:
    bounds = {} if bounds is None else bounds
    if not isinstance(bounds, dict):
        raise TypeError(f"bounds must be a dict or None, got {type(bounds).__name__}")
    full = {f"{c}_{t}" for c in _LOOPS for t in _TUNED}
    bad = set(bounds) - set(_TUNED) - full
    if bad:
        raise ValueError(f"bounds: unknown key(s) {sorted(bad)}; expected 'kp', 'ki', 'kd' or "
                         f"gain names such as 'roll_kp'")
    out = {}
    for c in chs:
        for t in _TUNED:
            b = bounds.get(f"{c}_{t}", bounds.get(t, _DEFAULT_BOUNDS[t]))
            if not isinstance(b, (tuple, list)) or len(b) != 2:
                raise ValueError(f"bounds[{c}_{t!r}] must be (low, high), got {b!r}")
            out[f"{c}_{t}"] = (b[0], b[1], "log")
    return out
