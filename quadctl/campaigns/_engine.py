"""The compiled campaign loop: RK4 steps with step-response metrics accumulated in the loop.

A campaign needs, per sample, the cost, the divergence and each channel's
step-response characteristics, but not the trajectories.  Storing
``N + 1`` samples of every signal for ten thousand runs is what would make a
campaign slow, so the characteristics are accumulated while the closed loop
is rolled: each step of the closed loop's RK4 step Function
(:attr:`~quadctl.simulation.ClosedLoop.step`, the very step behind
:func:`~quadctl.simulate`) also updates, per channel, the running extrema,
the last sample outside the settling band, the crossings of the rise limits
and the peak, with the values needed to interpolate the crossings exactly
as :func:`~quadctl.stepinfo` does.  :func:`finish` turns the accumulators
into :func:`~quadctl.stepinfo`'s characteristics (all but ``TransientTime``,
which needs the largest error of the whole run before its band is known).

A :class:`Job` is what a worker needs to run samples: the model's
constructor arguments (a :class:`~quadctl.model.QuadrotorModel` holds
CasADi symbols and is rebuilt, once per process, from them), the
controller, the scenario, the cost and the channels.  :func:`run_chunk`
is the task a worker runs; it is a pure function of the job and the
chunk's numbers, so the same samples give the same results bit for bit in
any process, thread or grouping.
"""

from __future__ import annotations

import hashlib
import math
import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _compile
from ..channels import channel as _channel
from ..controllers.base import REF_CHANNELS, Controller
from ..costs import get_cost
from ..model import QuadrotorModel
from ..params import QuadrotorParams
from ..scenarios import Scenario
from ..simulation import closed_loop
from ..simulation.closedloop import call_function, carried_step, finite_rule

__all__ = ["Job", "ACC_FIELDS", "METRICS", "fields_for", "run_chunk", "finish"]

#: Per-channel accumulators, in their order in the loop's state.
ACC_FIELDS = ("ymax", "ymin", "peak", "kpk", "kout", "ykout", "ykout1", "reached", "khi",
              "ynhi0", "ynhi1", "klo", "ynlo", "ynlo1", "prevyn", "smin", "smax")
_BIG = 1e300

#: The characteristics :func:`finish` returns per channel (stepinfo's names).
METRICS = ("RiseTime", "SettlingTime", "SettlingMin", "SettlingMax", "Overshoot",
           "Undershoot", "Peak", "PeakTime", "SteadyStateError")


@dataclass(frozen=True)
class Job:
    """What a worker needs to run samples of one campaign (picklable).

    Attributes
    ----------
    model_args : tuple
        ``(params vector, actuation, fidelity, ideal_actuators, allocation)``
        of the :class:`~quadctl.model.QuadrotorModel`.
    controller : Controller
    scenario : Scenario
    cost : str or Cost
    channels : tuple of str
        State names of the measured channels.
    metrics : tuple of str
        The characteristics to accumulate (names of :data:`METRICS`).
    rotor : bool
        Also the peak rotor speed and the saturated fraction.
    settling_threshold : float
    rise_limits : tuple of float
    backend : str
    """

    model_args: tuple
    controller: Controller
    scenario: Scenario
    cost: object
    channels: tuple
    metrics: tuple = METRICS
    rotor: bool = True
    settling_threshold: float = 0.02
    rise_limits: tuple = (0.1, 0.9)
    backend: str = "auto"

    @classmethod
    def make(cls, model: QuadrotorModel, controller, scenario, cost, channels,
             metrics=METRICS, rotor=True, settling_threshold=0.02, rise_limits=(0.1, 0.9),
             backend="auto") -> "Job":
        """A job for a model (stored as its constructor arguments)."""
        args = (tuple(model.params.to_vector().tolist()), model.actuation, model.fidelity,
                model.ideal_actuators, model.allocation)
        return cls(args, controller, scenario, cost, tuple(channels), tuple(metrics),
                   bool(rotor), float(settling_threshold),
                   tuple(float(v) for v in rise_limits), backend)

    def model(self) -> QuadrotorModel:
        """The model, built once per process."""
        return _model(self.model_args)


_MODELS: dict = {}
_LOCK = threading.RLock()
"""Guards the builds (models, closed loops, campaign loops): threads of one process,
e.g. the workers of an in-process Dask cluster, share these caches."""


def _model(args) -> QuadrotorModel:
    with _LOCK:
        m = _MODELS.get(args)
        if m is None:
            pv, actuation, fidelity, ideal, allocation = args
            m = _MODELS[args] = QuadrotorModel(QuadrotorParams.from_vector(np.array(pv)),
                                                actuation=actuation, fidelity=fidelity,
                                                ideal_actuators=ideal, allocation=allocation)
        return m


_FUNS: dict = {}


def _metric_fold(cl, idx: tuple, fields: tuple, rotor: bool):
    """``f(z0, acc0, k, p, pc, s, m) -> (zN, accN)``: the rolled step with metrics.

    ``idx``: the channels' state indices; ``fields``: the accumulators kept
    per channel; ``rotor``: also the peak rotor speed and the count of
    saturated samples (these need the closed loop's full step with its
    outputs; without them the loop integrates only the states the cost, the
    law and the divergence checks see, as :func:`~quadctl.evaluate_cost`).
    ``m = [y0 (C), yf (C), st, lo, hi]``.  Compiled to C where possible
    (cached on disk like the closed loop's own rolls).
    """
    key = (id(cl.step), idx, fields, rotor, cl.N)
    hit = _FUNS.get(key)
    if hit is not None and hit[0] is cl.step:
        return hit[1], hit[2]
    C = len(idx)
    if rotor:
        step = cl.step
        nz = cl.nz
        sizes = [step.size1_in(i) for i in range(1, 5)]
        z = ca.SX.sym("z", nz)
        k, p, pc, s = (ca.SX.sym(n, m) for n, m in zip(("k", "p", "pc", "s"), sizes))
        z_next, y = step(z, k, p, pc, s)
        rows = list(range(nz))

        def outputs(zz):
            return step(zz, k, p, pc, s)[1]

        # the last sample is followed by no step: a non-finite output there
        # (its command, references, disturbance) makes it a bad sample
        alive = z[nz - 2]
        z_last = ca.vertcat(z[:nz - 2], ca.if_else(ca.logic_and(
            alive > 0.5, ca.logic_not(finite_rule(y))), -1.0, alive),
            z[nz - 1])
    else:
        parts = cl.cost_parts
        z, z_next = parts[0], parts[1]
        z_last = parts[2] if len(parts) == 7 else None  # the loop's test of the last sample
        k, p, pc, s = parts[-4:]
        sizes = [k.shape[0], p.shape[0], pc.shape[0], s.shape[0]]
        rows = [int(v) for v in cl.final_index]
        nz = len(rows)
        y = None

        def outputs(zz):
            return None
    pos = tuple(rows.index(j) for j in idx)
    mv = ca.SX.sym("m", 2 * C + 3)
    na = len(fields) * C + (2 if rotor else 0)
    acc = ca.SX.sym("acc", na)
    acc_next = _update(acc, z, y, mv, pos, fields, nz)
    consts = ca.vertcat(k, p, pc, s, mv)
    # carry the constants in the fold's state (hoisting what depends on them
    # only), so no input is broadcast to every step
    stepc, cexpr, _ = carried_step(ca.vertcat(z, acc), ca.vertcat(z_next, acc_next),
                                    consts, "qc_mc_step")
    hoist = ca.Function("qc_mc_hoist", [k, p, pc, s, mv], [cexpr])
    tail = ca.Function("qc_mc_tail", [z, acc, k, p, pc, s, mv],
                       [_update(acc, z, outputs(z), mv, pos, fields, nz)])
    Z0 = ca.MX.sym("z0", nz)
    A0 = ca.MX.sym("acc0", na)
    K, Pm, PC, S, Mv = (ca.MX.sym(n, m) for n, m in
                        zip(("k", "p", "pc", "s", "m"), [*sizes, mv.shape[0]]))
    out = stepc.fold(cl.N)(ca.vertcat(Z0, A0, hoist(K, Pm, PC, S, Mv)))
    zN, aN = out[:nz], out[nz:nz + na]
    if z_last is not None:
        zN = ca.Function("qc_mc_last", [z, k, p, pc, s], [z_last])(zN, K, Pm, PC, S)
    aN = tail(zN, aN, K, Pm, PC, S, Mv)
    tag = hashlib.sha256(repr((cl.N, cl.dt, idx, fields, rotor)).encode()).hexdigest()[:10]
    f = ca.Function(f"qc_mc_{tag}", [Z0, A0, K, Pm, PC, S, Mv], [zN, aN],
                    ["z0", "acc0", "k", "p", "pc", "s", "m"], ["zN", "accN"])
    if cl.backend == "c":
        f = _compile.compile_function(f) or f
    _FUNS[key] = (cl.step, f, rows, {})
    return f, rows


def _mapped(cl, idx, fields, rotor, B: int, threads: int):
    f, rows = _metric_fold(cl, idx, fields, rotor)
    maps = _FUNS[(id(cl.step), idx, fields, rotor, cl.N)][3]
    if (B, threads) not in maps:
        maps[(B, threads)] = f if B == 1 else (
            f.map(B, "thread", threads) if threads > 1 else f.map(B, "serial"))
    return maps[(B, threads)], rows


def _update(acc, z, y, mv, pos, fields, nz):
    """The accumulators after one more sample (the state ``z``, outputs ``y``)."""
    C = len(pos)
    nf = len(fields)
    F = {n: i for i, n in enumerate(fields)}
    i = z[nz - 1]  # the sample's index (accepted steps so far)
    st, lo, hi = mv[2 * C], mv[2 * C + 1], mv[2 * C + 2]
    out = []
    for c, j in enumerate(pos):
        a = acc[nf * c:nf * (c + 1)]

        def A(name):
            return a[F[name]]
        yv, y0, yf = z[j], mv[c], mv[C + c]
        change = yf - y0
        new = {}
        if "reached" in F:
            yn = (yv - y0) / ca.if_else(change == 0, 1.0, change)
        if "ymax" in F:
            # extrema of y itself: (y - y0) / change is monotonic in y, so the
            # extrema of the normalised response follow exactly (in finish)
            new["ymax"] = ca.fmax(A("ymax"), yv)
            new["ymin"] = ca.fmin(A("ymin"), yv)
        if "peak" in F:
            dev = ca.fabs(yv - y0)
            better = dev > A("peak")
            new["peak"] = ca.if_else(better, dev, A("peak"))
            new["kpk"] = ca.if_else(better, i, A("kpk"))
        if "kout" in F:
            outside = ca.fabs(yv - yf) > st * ca.fabs(change)
            new["kout"] = ca.if_else(outside, i, A("kout"))
            new["ykout"] = ca.if_else(outside, yv, A("ykout"))
            new["ykout1"] = ca.if_else(i == A("kout") + 1, yv, A("ykout1"))
        if "reached" in F:
            reached = A("reached") > 0.5
            newly = ca.logic_and(ca.logic_not(reached), yn >= hi)
            below = ca.logic_and(ca.logic_not(reached), yn < lo)
            now = ca.logic_or(reached, yn >= hi)
            new["reached"] = ca.if_else(now, 1.0, 0.0)
            new["khi"] = ca.if_else(newly, i, A("khi"))
            new["ynhi0"] = ca.if_else(newly, A("prevyn"), A("ynhi0"))
            new["ynhi1"] = ca.if_else(newly, yn, A("ynhi1"))
            new["klo"] = ca.if_else(below, i, A("klo"))
            new["ynlo"] = ca.if_else(below, yn, A("ynlo"))
            new["ynlo1"] = ca.if_else(i == A("klo") + 1, yn, A("ynlo1"))
            new["prevyn"] = yn
            new["smin"] = ca.if_else(now, ca.fmin(A("smin"), yv), A("smin"))
            new["smax"] = ca.if_else(now, ca.fmax(A("smax"), yv), A("smax"))
        out.extend(new[n] for n in fields)
    if y is not None:
        g = acc[nf * C:]
        omega, sat = y[8:12], y[12:16]
        out.append(ca.fmax(g[0], ca.mmax(omega)))
        out.append(g[1] + ca.if_else(ca.mmax(sat) > 0.5, 1.0, 0.0))
    return ca.vertcat(*out) if out else ca.SX(0, 1)


#: accumulators needed by each characteristic
_NEEDS = {"RiseTime": ("reached", "khi", "ynhi0", "ynhi1", "klo", "ynlo", "ynlo1", "prevyn"),
          "SettlingTime": ("kout", "ykout", "ykout1"),
          "SettlingMin": ("reached", "prevyn", "khi", "ynhi0", "ynhi1", "smin", "smax"),
          "SettlingMax": ("reached", "prevyn", "khi", "ynhi0", "ynhi1", "smin", "smax"),
          "Overshoot": ("ymax", "ymin"), "Undershoot": ("ymax", "ymin"),
          "Peak": ("peak", "kpk"), "PeakTime": ("peak", "kpk"), "SteadyStateError": ()}


def fields_for(metrics) -> tuple:
    """The accumulators (in :data:`ACC_FIELDS` order) that ``metrics`` need."""
    need = set()
    for m in metrics:
        need.update(_NEEDS[m])
    if "reached" in need:  # the rise group is updated as a whole
        need.update(_NEEDS["RiseTime"] + ("smin", "smax"))
    return tuple(f for f in ACC_FIELDS if f in need)


def _acc0(fields, C: int, rotor: bool) -> np.ndarray:
    init = {"ymax": -_BIG, "smax": -_BIG, "ymin": _BIG, "smin": _BIG, "peak": -1.0,
            "kout": -1.0, "khi": -1.0, "klo": -1.0}
    a = np.array([init.get(f, 0.0) for f in fields])
    return np.concatenate([np.tile(a, C), [0.0, 0.0] if rotor else []])


def _reference_final(cl, S) -> np.ndarray:
    """The references at the end of the run (rows of ``S``), ``(B, len(REF_CHANNELS))``."""
    seen = {}
    res = np.empty((len(S), len(REF_CHANNELS)))
    for b, s in enumerate(S):
        key = s.tobytes()
        r = seen.get(key)
        if r is None:
            r = seen[key] = np.asarray(cl.ref_fn(cl.N * cl.dt, s))[:, 0]
        res[b] = r
    return res


def run_chunk(job: Job, K, P, X0, S, threads: int = 1) -> dict:
    """Run samples (one row of each of ``K, P, X0, S`` per sample).

    Parameters
    ----------
    job : Job
    K : numpy.ndarray
        ``(B, n_gains)`` gains.
    P : numpy.ndarray
        ``(B, n_params)`` plant parameters.
    X0 : numpy.ndarray
        ``(B, nx)`` initial plant states.
    S : numpy.ndarray
        ``(B, ns)`` scenario vectors.
    threads : int
        Threads of the compiled map.

    Returns
    -------
    dict
        ``zN`` ``(B, nz)`` final augmented states (NaN where a state is not
        integrated), ``acc`` ``(B, n_acc)`` accumulators, ``y0``/``yf``
        ``(B, C)`` initial and final values.
    """
    model = job.model()
    idx = tuple(model.state_names.index(c) for c in job.channels)
    fields = fields_for(job.metrics)
    B, C = len(K), len(idx)
    plain = not fields and not job.rotor  # final states only: the closed loop's own roll
    with _LOCK:
        cl = closed_loop(model, job.controller, job.scenario, job.cost, job.backend)
        if plain:
            f, rows = cl.mapped("final", B, max(1, min(threads, B))), \
                [int(v) for v in cl.final_index]
        else:
            f, rows = _mapped(cl, idx, fields, job.rotor, B, max(1, min(threads, B)))
    pc = model.params.to_vector()
    ref_state = [REF_CHANNELS.index(c) for c in job.channels]
    R0 = np.asarray(cl.ref_fn(0.0, S[0]))
    ref0 = {c: tuple(R0[i]) for i, c in enumerate(REF_CHANNELS)}
    Z0 = np.stack([np.concatenate([x, job.controller.initial_state(x, ref0), [0.0, 1.0, 0.0]])
                   for x in X0])
    y0 = X0[:, list(idx)]
    yf = _reference_final(cl, S)[:, ref_state]
    lo, hi = job.rise_limits
    Mv = np.hstack([y0, yf, np.tile([job.settling_threshold, lo, hi], (B, 1))])
    A0 = np.tile(_acc0(fields, C, job.rotor), (B, 1))
    PC = np.tile(pc, (B, 1)) if B > 1 else pc[None, :]
    if plain:
        (zr,), aN = call_function(f, [Z0, K, P, PC, S], [(B, len(rows))]), A0
    else:
        zr, aN = call_function(f, [Z0[:, rows], A0, K, P, PC, S, Mv],
                       [(B, len(rows)), (B, A0.shape[1])])
    zN = np.full((B, cl.nz), np.nan)
    zN[:, rows] = zr
    return {"zN": zN, "acc": aN, "y0": y0, "yf": yf}


def _crossing(k, v0, v1, level, dt):
    """``stepinfo``'s interpolated crossing on the segment ``k -> k + 1`` (arrays)."""
    tk, tk1 = k * dt, (k + 1) * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.clip((level - v0) / (v1 - v0), 0.0, 1.0)
    return np.where(v1 == v0, tk1, tk + frac * (tk1 - tk))


def finish(out: dict, job: Job, nx: int, nc: int, N: int, dt: float) -> dict:
    """Costs, divergence and per-channel characteristics from :func:`run_chunk`'s output.

    Returns
    -------
    dict
        ``cost, diverged, t_diverged, final_state, peak_rotor_speed,
        saturated_fraction`` (arrays over the samples; the last two NaN
        without ``job.rotor``) and ``metrics``: channel -> metric -> array.
    """
    zN, acc, y0, yf = out["zN"], out["acc"], out["y0"], out["yf"]
    fields = fields_for(job.metrics)
    nf = len(fields)
    st, (lo, hi) = job.settling_threshold, job.rise_limits
    # good samples: 0 .. steps, or 0 .. steps - 1 when sample ``steps`` itself was
    # bad (alive = -1), as the simulation's results count them
    steps = np.round(zN[:, nx + nc + 2]).astype(int)
    good = np.where(zN[:, nx + nc + 1] < -0.5, steps, steps + 1)
    div = good <= N
    n = N + 1
    nan = np.nan
    B = len(zN)
    metrics = {}
    for c, ch in enumerate(job.channels):
        a = acc[:, nf * c:nf * (c + 1)]
        col = {f: a[:, i] for i, f in enumerate(fields)}
        change = yf[:, c] - y0[:, c]
        zero = (change == 0.0) | (np.abs(change) <= 4 * np.finfo(float).eps
                                  * np.maximum(np.abs(y0[:, c]), np.abs(yf[:, c])))
        m = {}
        if "kout" in col:
            band = st * np.abs(change)
            kout = col["kout"]
            level = yf[:, c] + np.copysign(band, col["ykout"] - yf[:, c])
            m["SettlingTime"] = np.where(
                kout < 0, 0.0, np.where(kout >= n - 1, nan,
                                        _crossing(kout, col["ykout"], col["ykout1"], level, dt)))
        if "reached" in col:
            reached = col["reached"] > 0.5
            khi, klo = col["khi"], col["klo"]
            t_hi = np.where(khi == 0, 0.0,
                            _crossing(khi - 1, col["ynhi0"], col["ynhi1"], hi, dt))
            t_lo = np.where(klo < 0, 0.0, _crossing(klo, col["ynlo"], col["ynlo1"], lo, dt))
            m["RiseTime"] = np.where(reached, t_hi - t_lo, nan)
            m["SettlingMin"] = np.where(reached, col["smin"], nan)
            m["SettlingMax"] = np.where(reached, col["smax"], nan)
        if "ymax" in col:
            safe = np.where(zero, 1.0, change)
            up = change > 0
            ynmax = (np.where(up, col["ymax"], col["ymin"]) - y0[:, c]) / safe
            ynmin = (np.where(up, col["ymin"], col["ymax"]) - y0[:, c]) / safe
            m["Overshoot"] = 100.0 * np.maximum(0.0, ynmax - 1.0)
            m["Undershoot"] = 100.0 * np.maximum(0.0, -ynmin)
        if "peak" in col:
            m["Peak"] = col["peak"].copy()
            m["PeakTime"] = col["kpk"] * dt
        m["SteadyStateError"] = yf[:, c] - zN[:, _channel(ch).index]
        for name in ("RiseTime", "SettlingTime", "SettlingMin", "SettlingMax", "Overshoot",
                     "Undershoot"):
            if name in m:
                m[name] = np.where(zero, nan, m[name])
        metrics[ch] = {name: np.where(div, nan, m[name]) for name in job.metrics}
    cost = np.where(div, math.inf, zN[:, nx + nc])
    if job.rotor:
        g = acc[:, nf * len(job.channels):]
        peak_w, satf = g[:, 0].copy(), g[:, 1] / n
    else:
        peak_w = satf = np.full(B, nan)
    return {"cost": cost, "diverged": div,
            "t_diverged": np.where(div, good * dt, nan),
            "final_state": zN[:, :nx].copy(),
            "peak_rotor_speed": peak_w, "saturated_fraction": satf,
            "metrics": metrics}
