"""The closed loop: one builder of model + controller (+ scenario structure).

:func:`closed_loop` (or :class:`ClosedLoop`) composes a
:class:`~quadctl.model.QuadrotorModel` and a
:class:`~quadctl.controllers.base.Controller` into the closed-loop vector
field ``F(z, r, k, p, pc, d)``: ``z = [x, xc]`` the plant and controller
states, ``r`` the references with their time derivatives, ``k`` the gains,
``p`` the plant parameters, ``pc`` the parameters the controller believes
in and ``d`` the disturbance.  Everything that needs the closed loop is
derived from that one composition:

* the RK4 rolls behind :func:`~quadctl.simulate`,
  :func:`~quadctl.simulate_batch` and :func:`~quadctl.evaluate_cost`
  (references and disturbances given by the scenario as functions of time);
* :meth:`ClosedLoop.linearize`, the Jacobian linearization of the whole
  closed loop (a labelled python-control ``StateSpace``) about
  :meth:`ClosedLoop.equilibrium`;
* :meth:`ClosedLoop.as_iosystem`, the closed loop as a python-control
  ``NonlinearIOSystem``.
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections.abc import Mapping
from functools import cached_property

import casadi as ca
import numpy as np

from .. import _compile
from .._validate import named_vector
from ..channels import channel as _channel
from ..channels import channels as _channels
from ..controllers.base import REF_CHANNELS, Controller, RefView
from ..costs import Cost, get_cost
from ..model import DISTURBANCE_NAMES, STATE_NAMES, QuadrotorModel
from ..params import PARAM_NAMES
from ..scenarios import Scenario
from ._args import check_model_controller, gain_matrix, param_list

__all__ = ["ClosedLoop", "closed_loop", "clear_cache"]

_BIG = 1e10
_ORDERS = RefView.ORDERS
# the plant states whose |value| must stay below 90 degrees (the Euler singularity)
_TILT = (_channel("roll").index, _channel("pitch").index)


def _compose(model: QuadrotorModel, controller: Controller, x, xc, R, k, p, pc, d):
    """The closed loop's expressions: the one place where law and plant meet.

    ``R`` (``len(REF_CHANNELS) x ORDERS``) and ``d`` (6) may be symbols
    (linearization, python-control) or expressions of time (the rolled
    simulation).  Returns ``(u_cmd, xc_dot, uh, U, omega, sat, xdot)``: the
    law's command and controller-state derivative, and the plant driven by
    a command symbol ``uh`` (the law's output, or its held value):
    applied wrench, rotor speeds, saturation flags and ``x'``.
    """
    nc = controller.n_states
    law = controller.law(model, x, xc, RefView(R), k, pc)
    u_cmd = ca.vec(law.u)
    if u_cmd.shape[0] != 4:
        raise ValueError(f"{type(controller).__name__}.law returned u of shape {u_cmd.shape}")
    xcd = ca.vec(law.xc_dot) if nc else ca.SX(0, 1)
    if xcd.shape[0] != nc:
        raise ValueError(f"{type(controller).__name__}.law returned xc_dot with "
                         f"{xcd.shape[0]} entries for {nc} states")
    uh = ca.SX.sym("uh", 4)
    u_model = model.adapt_command(uh, controller.output, pc)
    U, omega, sat = model.actuate(x, u_model, p)
    xdot = model.dynamics(x, U, omega, p, d, u=model.apply_input_limits(u_model, p))
    return u_cmd, xcd, uh, U, omega, sat, xdot


def _model_key(model: QuadrotorModel) -> tuple:
    """What of a model changes the closed loop's expressions (not its parameters)."""
    return (model.actuation, model.fidelity, model.ideal_actuators, model.allocation)


def _finite(*parts):
    """1 where every entry of the expressions ``parts`` is finite (the finiteness rule).

    A sum is NaN or inf as soon as one term is, and ``|NaN| < inf`` is
    false, so one comparison of the summed entries tests every entry
    (``mmax`` and ``fmax`` skip NaN, and CasADi simplifies ``v == v`` and
    ``v - v`` away, so neither can test finiteness).
    """
    return ca.fabs(sum(ca.sum1(v) for v in parts)) < math.inf


def _carried_step(z, z_next, consts, name):
    """A fold step that carries its loop constants in its state.

    The subexpressions of ``z_next`` that depend on ``consts`` only (``1/Ixx``,
    ``m g``, ...) are hoisted out of the loop (``extract_parametric``); their
    values and the constants still used directly ride along in the fold's
    state, so no input is broadcast (and copied) to every step.

    Returns ``(step, cexpr, n_hoisted)``: ``step([z; c]) -> [z_next; c]`` and
    the expression of the carried values ``c`` in terms of ``consts``.
    """
    body, wsym, wexpr = ca.extract_parametric(z_next, consts)
    wsym = ca.vertcat(*wsym) if len(wsym) else ca.SX(0, 1)
    wexpr = ca.vertcat(*wexpr) if len(wexpr) else ca.SX(0, 1)
    rest = ca.symvar(body)
    extra = [v for v in ca.vertsplit(consts) if any(ca.is_equal(v, r) for r in rest)]
    csym = ca.vertcat(wsym, *extra) if extra else wsym
    cexpr = ca.vertcat(wexpr, *extra) if extra else wexpr
    carry = ca.SX.sym("carry", csym.shape[0])
    body = ca.substitute(body, csym, carry)
    step = ca.Function(name, [ca.vertcat(z, carry)], [ca.vertcat(body, carry)])
    return step, cexpr, wsym.shape[0]


class _Rolled:
    """The RK4 rolls of one closed-loop structure (cached by :func:`closed_loop`).

    Attributes are documented on :class:`ClosedLoop`, which forwards them.
    """

    def __init__(self, model: QuadrotorModel, controller: Controller, scenario: Scenario,
                 cost: Cost, backend: str = "auto"):
        self.dt, self.N = scenario.dt, scenario.n_steps
        nx, nc = model.nx, controller.n_states
        self.nx, self.nc = nx, nc
        k = ca.SX.sym("k", len(controller.gains_type.names()))
        p = ca.SX.sym("p", model.np)
        pc = ca.SX.sym("pc", model.np)
        # scenario numbers: references, disturbances, bounds (nx), cost weights (5)
        self._ref_sizes = [scenario.references[c].n_params for c in REF_CHANNELS]
        self._dist_sizes = [3] * len(scenario.disturbances)
        ns = sum(self._ref_sizes) + sum(self._dist_sizes) + nx + 5
        s = ca.SX.sym("s", ns)
        self.ns = ns
        t = ca.SX.sym("t")
        # references with derivatives by AD in t
        rows, off = [], 0
        for c, n in zip(REF_CHANNELS, self._ref_sizes):
            e = scenario.references[c].expression(t, s[off:off + n])
            off += n
            ders = [e]
            for _ in range(_ORDERS - 1):
                ders.append(ca.jacobian(ders[-1], t))
            rows.append(ca.horzcat(*ders))
        R = ca.vertcat(*rows)
        self.ref_fn = ca.Function("qc_ref", [t, s], [R])
        d = ca.SX.zeros(6)
        for dist in scenario.disturbances:
            i = DISTURBANCE_NAMES.index(dist.channel)
            d[i] = d[i] + dist.expression(t, s[off:off + 3])
            off += 3
        bounds = s[off:off + nx]
        self._bounds = slice(off, off + nx)
        off += nx
        w = s[off:off + 5]

        x = ca.SX.sym("x", nx)
        xc = ca.SX.sym("xc", nc)
        q = ca.SX.sym("q")
        u_cmd, xcd, uh, U, omega, sat, xdot = _compose(model, controller, x, xc, R, k, p, pc, d)
        P = model.param_dict(p)
        e = ca.vertcat(*[R[REF_CHANNELS.index(c.state), 0] - x[c.index] for c in _channels()])
        dU = U - ca.vertcat(P["mass"] * P["g"], 0, 0, 0)
        L = cost.integrand(t, e, dU, w)
        zc = ca.vertcat(x, xc, q)
        ode_expr = ca.vertcat(xdot, xcd, L)  # in terms of uh
        law_fn = ca.Function("law", [t, zc, k, pc, s], [u_cmd])
        ode_u = ca.Function("ode_u", [t, zc, uh, k, p, pc, s], [ode_expr])
        self.ode = ca.Function("ode", [t, zc, k, p, pc, s],
                               [ode_u(t, zc, law_fn(t, zc, k, pc, s), k, p, pc, s)],
                               ["t", "z", "k", "p", "pc", "s"], ["zdot"])
        out = ca.Function("out", [t, zc, k, p, pc, s],
                          [ca.substitute(ca.vertcat(uh, U, omega, sat, R[:, 0], d), uh, u_cmd)])
        # the signals of a sample given by time alone (reference values and
        # the disturbance), summed: one number that is NaN or inf as soon as
        # one of them is (see the finiteness rule in rk4_step)
        sig_fn = ca.Function("qc_sig", [t, s], [ca.sum1(R[:, 0]) + ca.sum1(d)])
        hold = scenario.sample_and_hold
        nz = nx + nc + 1
        h = self.dt
        # which states each derivative depends on (through the law as well)
        cont_expr = ca.substitute(ode_expr, uh, u_cmd)

        def rk4_step(keep):
            """One RK4 step of z = [zc[keep], alive, idx]; states outside ``keep``
            must not influence those inside (they are held at zero)."""
            nk_ = len(keep)
            z = ca.SX.sym("z", nk_ + 2)
            full = ca.SX.zeros(nz)
            for j, i in enumerate(keep):
                full[i] = z[j]
            f = ca.Function("ode_r", [t, zc, uh, k, p, pc, s], [ode_expr[keep]])
            zr, alive, idx = z[:nk_], z[nk_], z[nk_ + 1]

            def expand(v):
                fz = ca.SX(full)
                for j, i in enumerate(keep):
                    fz[i] = v[j]
                return fz

            tk = idx * h
            u_k = law_fn(tk, expand(zr), k, pc, s)  # the command at the sample

            def F(tt, v):
                fz = expand(v)
                u = u_k if hold else law_fn(tt, fz, k, pc, s)
                return f(tt, fz, u, k, p, pc, s)

            k1 = F(tk, zr)
            k2 = F(tk + h / 2, zr + h / 2 * k1)
            k3 = F(tk + h / 2, zr + h / 2 * k2)
            k4 = F(tk + h, zr + h * k3)
            zn = zr + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            xi = [j for j, i in enumerate(keep) if i < nx]
            # The finiteness rule (_finite).  Sample k is bad if
            # its state is not finite or out of range (an entry beyond _BIG or
            # outside the bounds), or its command, reference values,
            # disturbance or vector field are not finite.  The step from
            # sample k is accepted if sample k is good, tested here for its
            # command, references, disturbance and vector field (its state
            # was tested as the previous step's new state, or before the run
            # for sample 0: _first_samples_ok), and the new state is good.
            sample_ok = _finite(u_k, sig_fn(tk, s), k1)
            next_ok = ca.logic_and(_finite(zn), ca.mmax(ca.fabs(zn)) < _BIG)
            next_ok = ca.logic_and(
                next_ok, ca.mmax(ca.fabs(zn[xi]) - bounds[[keep[j] for j in xi]]) < 0)
            ok = ca.logic_and(alive > 0.5, ca.logic_and(sample_ok, next_ok))
            # a rejected step freezes the run at sample k; alive records why
            # (0: the new state was bad, -1: sample k itself was), once
            dead = ca.if_else(alive > 0.5, ca.if_else(sample_ok, 0.0, -1.0), alive)
            z_next = ca.if_else(ok, ca.vertcat(zn, 1.0, idx + 1), ca.vertcat(zr, dead, idx))
            # the last sample is followed by no step: the same test of it, once
            # per run, after the roll
            z_last = ca.vertcat(zr, ca.if_else(ca.logic_and(alive > 0.5, ca.logic_not(sample_ok)),
                                               -1.0, alive), idx)
            # share repeated subexpressions (the same sin/cos in plant and law)
            return z, ca.cse(z_next), tk, zr, ca.cse(z_last)

        # trajectories: every state
        z, z_next, tk, zr, z_last = rk4_step(list(range(nz)))
        # one elimination over both, so the sample's outputs share the first RK4 stage
        both = ca.cse(ca.vertcat(z_next, out(tk, zr, k, p, pc, s)))
        z_next, y = both[:nz + 2], both[nz + 2:]
        self.step = ca.Function("qc_step", [z, k, p, pc, s], [z_next, y],
                                ["z", "k", "p", "pc", "s"], ["z_next", "y"])
        self.nz = nz + 2
        self.ny = y.shape[0]

        # costs: only the states the cost, the law or a divergence check can see
        # (e.g. x and y for attitude/altitude control), found from the
        # structural sparsity of the closed-loop Jacobian
        dep = ca.jacobian(cont_expr, zc).sparsity()
        rows, cols = dep.get_triplet()
        needs = {}
        for r_, c_ in zip(rows, cols):
            needs.setdefault(r_, set()).add(c_)
        keep = {nz - 1, *_TILT}
        keep |= {STATE_NAMES.index(n) for n in scenario.bounds}
        stack = list(keep)
        while stack:
            i = stack.pop()
            for j in needs.get(i, ()):
                if j not in keep:
                    keep.add(j)
                    stack.append(j)
        keep = sorted(keep)
        zf, zf_next, _, _, zf_last = rk4_step(keep)
        self.final_index = np.array(keep + [nz, nz + 1])
        # Hoist what depends only on the constants (1/Ixx, m g, ...) out of the
        # loop, and carry the hoisted values in the fold's state: no per-step
        # copy of broadcast inputs (mapaccum would repmat them N times).
        consts = ca.vertcat(k, p, pc, s)
        step_c, cexpr, self.n_hoisted = _carried_step(zf, zf_next, consts, "qc_stepc")
        hoist = ca.Function("qc_hoist", [k, p, pc, s], [cexpr])
        self._cost_parts = (zf, zf_next, zf_last, k, p, pc, s)
        self._special = {}

        Z0 = ca.MX.sym("z0", nz + 2)
        K, Pm, PC, S = (ca.MX.sym(n, v.shape[0]) for n, v in
                        (("k", k), ("p", p), ("pc", pc), ("s", s)))
        # trajectories on CasADi's VM: chunks of M steps (mapaccum broadcasts the
        # constants over the M steps of a chunk only, which stays in cache), the
        # chunks rolled by an outer mapaccum that carries the constants in its
        # state.  Compiled, the same steps run as one C loop (_traj_source).
        M = max(m for m in range(1, 251) if self.N % m == 0)
        inner = self.step.mapaccum("qc_inner", M)
        nconst = consts.shape[0]
        zcar = ca.MX.sym("zc", nz + 2 + nconst)
        cpart = zcar[nz + 2:]
        sizes = np.cumsum([0, k.shape[0], p.shape[0], pc.shape[0], s.shape[0]]).tolist()
        parts = [cpart[sizes[i]:sizes[i + 1]] for i in range(4)]
        Zc, Yc = inner(zcar[:nz + 2], *parts)
        chunk = ca.Function("qc_chunk", [zcar], [ca.vertcat(Zc[:, -1], cpart), Zc, Yc])
        _, Zs, Ys = chunk.mapaccum("qc_outer", self.N // M)(ca.vertcat(Z0, K, Pm, PC, S))
        last = ca.Function("qc_out", [z, k, p, pc, s], [y])(Zs[:, -1], K, Pm, PC, S)
        zlast = ca.Function("qc_last", [z, k, p, pc, s], [z_last])(Zs[:, -1], K, Pm, PC, S)
        tag = f"{abs(hash((self.N, self.dt))) % 10**8}"
        traj = ca.Function(f"qc_traj_{tag}", [Z0, K, Pm, PC, S],
                           [ca.horzcat(Z0, Zs[:, :self.N - 1], zlast), ca.horzcat(Ys, last)],
                           ["z0", "k", "p", "pc", "s"], ["Z", "Y"])
        # the same roll as one C loop over the same step, out and last
        # Functions, writing every sample straight into the outputs (the
        # CasADi roll above is what CasADi's VM runs, and the signature the
        # compiled loop is checked against)
        self._traj_parts = (
            ca.Function(f"qc_traj_{tag}_step", [z, k, p, pc, s], [z_next, y]),
            ca.Function(f"qc_traj_{tag}_out", [z, k, p, pc, s], [y]),
            ca.Function(f"qc_traj_{tag}_last", [z, k, p, pc, s], [z_last]))
        # the step's expressions, for the compiled loop that computes its
        # time-only part ahead (_split_step)
        self._traj_sym = (z, z_next, y, (k, p, pc, s), f"qc_traj_{tag}")
        zc0 = ca.vertcat(Z0[self.final_index.tolist()], hoist(K, Pm, PC, S))
        fin_last = ca.Function("qc_flast", [zf, k, p, pc, s], [zf_last])
        final = ca.Function(f"qc_final_{tag}", [Z0, K, Pm, PC, S],
                            [fin_last(step_c.fold(self.N)(zc0)[:len(self.final_index)],
                                      K, Pm, PC, S)],
                            ["z0", "k", "p", "pc", "s"], ["zN"])
        if backend not in ("auto", "c", "vm"):
            raise ValueError(f"backend must be 'auto', 'c' or 'vm', got {backend!r}")
        self._want = backend
        self._fun = {"traj": traj, "final": final}
        self._compiled = {}
        self._maps = {}
        self.backend = "vm" if backend == "vm" or _compile.compiler() is None else "c"

    @property
    def cost_parts(self) -> tuple:
        """The cost roll's step, for code that builds its own roll on it (campaigns).

        ``(z, z_next, z_last, k, p, pc, s)``: the reduced augmented state
        ``z`` (the states of :attr:`final_index`), one RK4 step ``z_next``
        with the finiteness rule, the test of the last sample ``z_last``,
        and the symbols of the gains, plant and controller parameters and
        scenario numbers (CasADi SX).
        """
        return self._cost_parts

    def _get(self, which):
        """The rolled Function, compiled to C on first use (cached on disk)."""
        f = self._compiled.get(which)
        if f is None:
            f = self._fun[which]
            if self._want in ("auto", "c") and self.backend == "c":
                src = (_traj_source(f, *self._traj_parts, self.N,
                                    split=_split_step(*self._traj_sym))
                       if which == "traj" else None)
                cf = _compile.compile_function(f, source=src)
                if cf is not None:
                    f = cf
                elif self._want == "c":
                    raise RuntimeError(f"backend='c' requested but {f.name()} could not be "
                                       f"compiled (see the warning above); use backend='auto' "
                                       f"to fall back to CasADi's VM")
                else:
                    self.backend = "vm"
            elif self._want == "c":
                raise RuntimeError("backend='c' requested but no C compiler was found")
            self._compiled[which] = f
        return f

    @property
    def traj(self):
        """``traj(z0, k, p, pc, s) -> (Z, Y)``, compiled on first use."""
        return self._get("traj")

    @property
    def final(self):
        """``final(z0, k, p, pc, s) -> zN``, compiled on first use."""
        return self._get("final")

    # -- numbers ----------------------------------------------------------------
    def scenario_vector(self, scenario: Scenario, cost: Cost) -> np.ndarray:
        """The numbers ``s`` of a scenario and a cost, as the loop reads them.

        Parameters
        ----------
        scenario : Scenario
            Must have this loop's structure (:meth:`Scenario.structure_key`).
        cost : Cost
            Must be of this loop's kind; its weights are used.

        Returns
        -------
        numpy.ndarray
            Shape ``(ns,)``: every reference's values (channels in
            ``REF_CHANNELS`` order), every disturbance's values, the
            absolute-value bound of each state (``inf`` where unbounded,
            at most pi/2 for ``phi`` and ``theta``) and the cost's
            :meth:`~quadctl.costs.Cost.weight_vector`.
        """
        v = []
        for c in REF_CHANNELS:
            v.extend(scenario.references[c].values())
        for dist in scenario.disturbances:
            v.extend(dist.values())
        b = np.full(self.nx, math.inf)
        b[list(_TILT)] = math.pi / 2
        for n, val in scenario.bounds.items():
            i = STATE_NAMES.index(n)
            b[i] = min(b[i], val)
        v.extend(b.tolist())
        v.extend(cost.weight_vector().tolist())
        return np.array(v, dtype=float)

    def _first_samples_ok(self, Z0, S) -> np.ndarray:
        """Whether the initial augmented states ``Z0`` (rows) are good samples.

        The test of the rolled loop's new states, applied before the run to
        sample 0 (which no step produces): every entry of ``[x, xc, cost]``
        finite and below ``1e10`` in magnitude, every plant state strictly
        inside its bound in ``S`` (:meth:`scenario_vector`).

        Parameters
        ----------
        Z0 : numpy.ndarray
            Shape ``(B, nz)``.
        S : numpy.ndarray
            The scenario vector.

        Returns
        -------
        numpy.ndarray of bool
            Shape ``(B,)``.
        """
        Z0 = np.atleast_2d(np.asarray(Z0, dtype=float))
        zc = Z0[:, :self.nx + self.nc + 1]
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(zc).all(axis=1) & (np.abs(zc) < _BIG).all(axis=1)
            ok &= (np.abs(Z0[:, :self.nx]) - np.asarray(S, float)[self._bounds] < 0).all(axis=1)
        return ok

    def specialized_final(self, P, PC, S, B: int, workers: int):
        """The cost fold with the plant, controller and scenario numbers built in.

        For tuning, where only the gains change: the numbers become constants
        of the generated code (zero drag or disturbance terms vanish, inverse
        inertias fold), so each step is cheaper.  Compiled once per distinct
        ``(P, PC, S)`` and batch size (cached in memory and on disk).

        Parameters
        ----------
        P, PC, S : numpy.ndarray
            Plant parameters, controller parameters and scenario numbers.
        B : int
            Batch size.
        workers : int
            Threads.

        Returns
        -------
        casadi.Function
            ``f(z0, k) -> zN`` mapped over ``B``.
        """
        base = self._specialized(P, PC, S)
        if "f" not in base:  # the whole roll as one compiled fold (built on first use)
            step, fin_last, Z0, K, zc0 = base["parts"]
            f = ca.Function(f"qc_special_{base['tag']}_{self.N}", [Z0, K],
                            [fin_last(step.fold(self.N)(zc0)[:len(self.final_index)], K)],
                            ["z0", "k"], ["zN"])
            base["f"] = (_compile.compile_function(f) or f) if self.backend == "c" else f
        maps = base.setdefault("maps", {})
        if (B, workers) not in maps:
            f = base["f"]
            maps[(B, workers)] = f if B == 1 else (
                f.map(B, "thread", workers) if workers > 1 else f.map(B, "serial"))
        return maps[(B, workers)]

    def _specialized(self, P, PC, S):
        """The specialized pieces for ``(P, PC, S)`` (built once, cached in memory):
        the carried step and what the rolls around it need."""
        key = (np.asarray(P, float).tobytes(), np.asarray(PC, float).tobytes(),
               np.asarray(S, float).tobytes())
        base = self._special.get(key)
        if base is None:
            zf, zf_next, zf_last, k, p, pc, s = self._cost_parts
            const = ca.DM(np.concatenate([P, PC, S]))
            body = ca.substitute(zf_next, ca.vertcat(p, pc, s), const)
            fin_last = ca.Function("qc_flasts", [zf, k], [ca.substitute(
                zf_last, ca.vertcat(p, pc, s), const)])
            step, cexpr, _ = _carried_step(zf, body, k, "qc_steps")
            hoist = ca.Function("qc_hoists", [k], [cexpr])
            Z0 = ca.MX.sym("z0", self.nz)
            K = ca.MX.sym("k", k.shape[0])
            zc0 = ca.vertcat(Z0[self.final_index.tolist()], hoist(K))
            tag = hashlib.sha256(b"".join(key)).hexdigest()[:10]
            base = self._special[key] = {"parts": (step, fin_last, Z0, K, zc0),
                                         "step": step, "fin_last": fin_last,
                                         "start": ca.Function(f"qc_start_{tag}", [Z0, K], [zc0]),
                                         "tag": tag}
        return base

    def chunk_steps(self) -> int:
        """Steps per chunk of the stoppable roll (:meth:`specialized_until`), 0 if none.

        The largest divisor of ``N`` in ``[N / 40, N / 20]`` (500 for the
        10 000 steps of 10 s at 1 ms): a run is checked against its bound
        after every chunk, 20 to 40 times per run.
        """
        N = self.N
        fits = [m for m in range(max(1, -(-N // 40)), N // 20 + 1) if N % m == 0]
        return max(fits) if fits and N >= 20 else 0

    def specialized_until(self, P, PC, S, Z0, K, stop_above, workers: int):
        """:meth:`specialized_final`'s roll, stopping runs whose cost passed a bound.

        Rolled in SIMD lanes when :meth:`lane_roll` (every run checked after
        every step), else in chunks of :meth:`chunk_steps` steps; after each
        step or chunk, the runs whose running cost (non-decreasing: every cost's
        integrand is >= 0, and RK4 adds non-negative stage values) is above
        ``stop_above`` stop, and so do the runs that have diverged (a
        diverged run's state is frozen).  A run that goes on computes
        exactly what the whole roll computes (the same step, in the same
        order); a stopped one keeps its state at the stop, so its cost there
        is a lower bound of its final cost, already above its bound.

        Parameters
        ----------
        P, PC, S : numpy.ndarray
            As :meth:`specialized_final`.
        Z0, K : numpy.ndarray
            Shapes ``(B, nz)`` and ``(B, n_gains)``.
        stop_above : numpy.ndarray
            Shape ``(B,)``: stop a run once its cost is above this (``inf``:
            never, NaN is ``inf``).
        workers : int
            Threads.

        Returns
        -------
        ZR : numpy.ndarray
            Shape ``(B, len(final_index))``: as :meth:`specialized_final`'s
            output for the runs that went to the end.
        stopped : numpy.ndarray of bool
            Shape ``(B,)``: the runs stopped by their bound.
        steps : int
            Steps run, summed over the runs.
        """
        base = self._specialized(P, PC, S)
        B = Z0.shape[0]
        if self.lane_roll(P, PC, S):
            return self._lanes_until(base, Z0, K, stop_above, workers)
        M = self.chunk_steps()
        if "chunk" not in base:
            step = base["step"]
            zc = step.mx_in(0)
            f = ca.Function(f"qc_chunk_{base['tag']}_{M}", [zc], [step.fold(M)(zc)])
            base["chunk"] = (_compile.compile_function(f) or f) if self.backend == "c" else f
        nzc = base["start"].size1_out(0)
        nf = len(self.final_index)
        (ZC,) = _call(base["start"].map(B, "serial") if B > 1 else base["start"], [Z0, K],
                      [(B, nzc)])
        bound = np.where(np.isnan(stop_above), np.inf, np.asarray(stop_above, dtype=float))
        iq = int(np.flatnonzero(self.final_index == self.nx + self.nc)[0])
        ia = int(np.flatnonzero(self.final_index == self.nx + self.nc + 1)[0])
        live = np.flatnonzero(ZC[:, ia] > 0.5)
        stopped = np.zeros(B, dtype=bool)
        steps = 0
        chunks = base.setdefault("chunk_maps", {})
        for _ in range(self.N // M):
            if not live.size:
                break
            n = live.size
            w = max(1, min(workers, n))
            if (n, w) not in chunks:
                chunks[(n, w)] = base["chunk"] if n == 1 else base["chunk"].map(
                    n, "thread", w) if w > 1 else base["chunk"].map(n, "serial")
            (ZC[live],) = _call(chunks[(n, w)], [ZC[live]], [(n, nzc)])
            steps += n * M
            over = ZC[live, iq] > bound[live]
            stopped[live[over]] = True
            live = live[~over & (ZC[live, ia] > 0.5)]
        done = ~stopped
        ZR = np.array(ZC[:, :nf])
        if done.any():
            fl = base["fin_last"]
            nd = int(done.sum())
            (ZR[done],) = _call(fl.map(nd, "serial") if nd > 1 else fl,
                                [ZC[done, :nf], K[done]], [(nd, nf)])
        return ZR, stopped, steps

    def lane_roll(self, P, PC, S) -> bool:
        """Whether :meth:`specialized_until` rolls ``(P, PC, S)`` in SIMD lanes.

        It does when the C backend is in use and the lane code compiles (the
        step's operations all have a lane translation, see
        :func:`quadctl._compile.lane_source`): :data:`_LANES` runs per lane
        group, lanes refilled with the next run as soon as one ends, the
        runs spread over the threads; every run computes the same numbers
        wherever it runs.  Otherwise it rolls in chunks of
        :meth:`chunk_steps` steps with CasADi's fold.
        """
        base = self._specialized(P, PC, S)
        if "lanes" not in base:
            base["lanes"] = _lane_roll(base["step"], base["tag"]) if self.backend == "c" else None
        return base["lanes"] is not None

    def _lanes_until(self, base, Z0, K, stop_above, workers):
        import ctypes

        B = Z0.shape[0]
        nzc = base["start"].size1_out(0)
        nf = len(self.final_index)
        (ZC,) = _call(_serial_map(base, "start", B), [Z0, K], [(B, nzc)])
        bound = np.ascontiguousarray(np.where(np.isnan(stop_above), np.inf, stop_above),
                                     dtype=float)
        iq = int(np.flatnonzero(self.final_index == self.nx + self.nc)[0])
        ia = int(np.flatnonzero(self.final_index == self.nx + self.nc + 1)[0])
        out = ZC.copy()
        status = np.zeros(B, dtype=np.intc)
        live = np.ascontiguousarray(ZC[:, ia] > 0.5)
        rows = np.flatnonzero(live)
        steps = 0
        if rows.size:
            z0 = np.ascontiguousarray(ZC[rows])
            zo = np.empty_like(z0)
            st = np.zeros(rows.size, dtype=np.intc)
            b = np.ascontiguousarray(bound[rows])
            dp = ctypes.POINTER(ctypes.c_double)
            steps = base["lanes"](z0.ctypes.data_as(dp), b.ctypes.data_as(dp),
                                  zo.ctypes.data_as(dp),
                                  st.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
                                  rows.size, self.N, iq, ia, max(1, int(workers)))
            out[rows], status[rows] = zo, st
        stopped = status == 1
        ZR = np.array(out[:, :nf])
        done = ~stopped
        if done.any():
            nd = int(done.sum())
            (ZR[done],) = _call(_serial_map(base, "fin_last", nd), [out[done, :nf], K[done]],
                                [(nd, nf)])
        return ZR, stopped, int(steps)

    def mapped(self, which: str, B: int, workers: int):
        """The rolled Function mapped over a batch (cached).

        Parameters
        ----------
        which : {"traj", "final"}
        B : int
            Batch size; 1 returns the Function itself.
        workers : int
            Threads (``Function.map(B, "thread", workers)``); 1 maps
            serially.

        Returns
        -------
        casadi.Function
        """
        key = (which, B, workers)
        if key not in self._maps:
            f = self.traj if which == "traj" else self.final
            self._maps[key] = f if B == 1 else (
                f.map(B, "thread", workers) if workers > 1 else f.map(B, "serial"))
        return self._maps[key]


_LANES = 4
"""Runs per SIMD lane group of the lane roll (four doubles: AVX)."""

_LANE_DRIVER = r"""
#include <pthread.h>
#include <string.h>

typedef struct {
    const double *z0, *bound; double *z; int *status; long long steps;
    int B, N, iq, ia, *next; pthread_mutex_t *lock;
} job_t;

static int grab(job_t *j) {
    pthread_mutex_lock(j->lock);
    int i = (*j->next)++;
    pthread_mutex_unlock(j->lock);
    return i < j->B ? i : -1;
}

static void *work(void *arg) {
    job_t *j = (job_t *)arg;
    vd s[NZ], t[NZ];
    int who[NL], cnt[NL], l, k, any = 0;
    memset(s, 0, sizeof s);
    for (l = 0; l < NL; ++l) {
        who[l] = grab(j); cnt[l] = 0;
        if (who[l] >= 0) {
            for (k = 0; k < NZ; ++k) s[k][l] = j->z0[(long)who[l] * NZ + k];
            any = 1;
        }
    }
    while (any) {
        STEP(s, t);
        memcpy(s, t, sizeof s);
        any = 0;
        for (l = 0; l < NL; ++l) {
            if (who[l] < 0) continue;
            int i = who[l], st = -1;
            cnt[l]++;
            if (!(s[j->ia][l] > 0.5)) st = 2;                 /* diverged: frozen from here */
            else if (s[j->iq][l] > j->bound[i]) st = 1;      /* above its bound: stopped */
            else if (cnt[l] == j->N) st = 0;                 /* the whole roll */
            if (st >= 0) {
                for (k = 0; k < NZ; ++k) j->z[(long)i * NZ + k] = s[k][l];
                j->status[i] = st; j->steps += cnt[l];
                who[l] = grab(j); cnt[l] = 0;
                if (who[l] >= 0)
                    for (k = 0; k < NZ; ++k) s[k][l] = j->z0[(long)who[l] * NZ + k];
            }
            if (who[l] >= 0) any = 1;
        }
    }
    return 0;
}

long long qc_lanes(const double *z0, const double *bound, double *z, int *status, int B, int N,
                   int iq, int ia, int threads) {
    pthread_t th[64]; job_t jobs[64]; int next = 0, n, ok[64];
    pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
    long long steps = 0;
    if (threads < 1) threads = 1;
    if (threads > 64) threads = 64;
    for (n = 0; n < threads; ++n) {
        jobs[n] = (job_t){z0, bound, z, status, 0, B, N, iq, ia, &next, &lock};
        ok[n] = n > 0 && pthread_create(&th[n], 0, work, &jobs[n]) == 0;
    }
    work(&jobs[0]);
    for (n = 1; n < threads; ++n) {
        if (ok[n]) pthread_join(th[n], 0); else work(&jobs[n]);
    }
    for (n = 0; n < threads; ++n) steps += jobs[n].steps;
    return steps;
}
"""


def _serial_map(base: dict, name: str, B: int):
    """``base[name]`` mapped serially over ``B`` (cached in ``base``)."""
    maps = base.setdefault("serial_maps", {})
    if (name, B) not in maps:
        maps[(name, B)] = base[name] if B == 1 else base[name].map(B, "serial")
    return maps[(name, B)]


def _lane_roll(step: ca.Function, tag: str):
    """The carried step rolled in SIMD lanes (a ctypes function), or ``None``.

    ``qc_lanes(z0, bound, z, status, B, N, iq, ia, threads) -> steps``: each
    of the ``B`` runs (rows of ``z0``, the carried states) takes up to ``N``
    steps in one of the :data:`_LANES` lanes of a thread; it leaves its lane
    when it has taken ``N`` steps (``status`` 0), when its running cost
    ``z[iq]`` is above ``bound`` (1) or when it has diverged (``z[ia] <=
    0.5``, 2: its state is frozen from there on), and the lane takes the
    next run.  Every run computes the same numbers in whichever lane,
    thread or company it runs, so the results do not depend on ``threads``.
    """
    import ctypes

    try:
        src = _compile.lane_source(step, "qc_lstep", _LANES)
    except NotImplementedError:
        return None
    src += f"#define NZ {step.nnz_in(0)}\n#define STEP qc_lstep\n" + _LANE_DRIVER
    lib = _compile.compile_library(f"qc_lanes_{tag}", src, ("-fno-math-errno", "-pthread"))
    if lib is None:
        return None
    fn = lib.qc_lanes
    P = ctypes.POINTER
    fn.argtypes = [P(ctypes.c_double), P(ctypes.c_double), P(ctypes.c_double), P(ctypes.c_int),
                   ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int]
    fn.restype = ctypes.c_longlong
    fn._lib = lib  # keep the library loaded with the function
    return fn


_TRAJ_LOOP = r"""
/* the trajectory roll: QC_N steps written straight into Z and Y */
static int qc_roll(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w) {
  const casadi_real **a1 = arg + 5;
  casadi_real **r1 = res + 2, *Z = res[0], *Y = res[1];
  casadi_real *zt = w, *za = w + QC_NZ, *yt = w + 2 * QC_NZ, *ws = w + 2 * QC_NZ + QC_NY;
  casadi_real *zc = Z ? Z : za, *zn;
  casadi_int i, j;
  for (j = 0; j < QC_NZ; ++j) zc[j] = arg[0] ? arg[0][j] : 0;
  for (j = 1; j < 5; ++j) a1[j] = arg[j];
  for (i = 0; i < QC_N; ++i) {
    /* the state after the last step goes to a scratch column: Z's last
       column is QC_LAST of it */
    zn = (i == QC_N - 1 || !Z) ? (zc == zt ? za : zt) : Z + (i + 1) * QC_NZ;
    a1[0] = zc; r1[0] = zn; r1[1] = Y ? Y + i * QC_NY : yt;
    if (QC_STEP(a1, r1, iw, ws, 0)) return 1;
    zc = zn;
  }
  a1[0] = zc;
  r1[0] = Y ? Y + QC_N * QC_NY : yt;
  if (QC_OUT(a1, r1, iw, ws, 0)) return 1;
  r1[0] = Z ? Z + QC_N * QC_NZ : (zc == zt ? za : zt);
  return QC_LAST(a1, r1, iw, ws, 0);
}
"""

_TRAJ_LOOP_SPLIT = r"""
/* the trajectory roll, each step's time-only values computed ahead (QC_PRE,
   NL samples at a time) for chunks of QC_CH samples */
static int qc_roll(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w) {
  const casadi_real **a1 = arg + 5;
  casadi_real **r1 = res + 2, *Z = res[0], *Y = res[1];
  casadi_real *zt = w, *za = w + QC_NZ, *yt = w + 2 * QC_NZ, *wt = w + 2 * QC_NZ + QC_NY;
  casadi_real *w1 = wt + QC_CH * QC_NW, *ws = w1 + QC_NW;
  casadi_real *zc = Z ? Z : za, *zn;
  const casadi_real *wi;
  const casadi_int nc[4] = {QC_NK, QC_NP, QC_NPC, QC_NS};
  casadi_int i, j, e, l, c, o, lo = 0, hi = 0;
  casadi_real wid = -1;  /* the sample whose values w1 holds */
  vd xin[QC_NPIN], yw[QC_NW];
  for (j = 0; j < QC_NZ; ++j) zc[j] = arg[0] ? arg[0][j] : 0;
  for (o = 1, j = 0; j < 4; o += nc[j], ++j)      /* the loop constants, in every lane */
    for (e = 0; e < nc[j]; ++e)
      for (l = 0; l < NL; ++l) xin[o + e][l] = arg[j + 1] ? arg[j + 1][e] : 0;
  for (i = 0; i < QC_N; ++i) {
    casadi_real id = zc[QC_NZ - 1];
    if (id == (casadi_real)i) {
      if (i >= hi) {
        for (lo = i, hi = i + QC_CH, c = 0; c < QC_CH; c += NL) {
          for (l = 0; l < NL; ++l) xin[0][l] = (casadi_real)(i + c + l);
          QC_PRE(xin, yw);
          for (l = 0; l < NL; ++l)
            for (j = 0; j < QC_NW; ++j) wt[(c + l) * QC_NW + j] = yw[j][l];
        }
      }
      wi = wt + (i - lo) * QC_NW;
    } else {  /* a frozen run (its index stopped at a rejected step): once */
      if (id != wid) {
        for (l = 0; l < NL; ++l) xin[0][l] = id;
        QC_PRE(xin, yw);
        for (j = 0; j < QC_NW; ++j) w1[j] = yw[j][0];
        wid = id;
      }
      wi = w1;
    }
    zn = (i == QC_N - 1 || !Z) ? (zc == zt ? za : zt) : Z + (i + 1) * QC_NZ;
    a1[0] = zc; a1[1] = wi;
    for (j = 1; j < 5; ++j) a1[j + 1] = arg[j];
    r1[0] = zn; r1[1] = Y ? Y + i * QC_NY : yt;
    if (QC_STEP(a1, r1, iw, ws, 0)) return 1;
    zc = zn;
  }
  a1[0] = zc;
  for (j = 1; j < 5; ++j) a1[j] = arg[j];
  r1[0] = Y ? Y + QC_N * QC_NY : yt;
  if (QC_OUT(a1, r1, iw, ws, 0)) return 1;
  r1[0] = Z ? Z + QC_N * QC_NZ : (zc == zt ? za : zt);
  return QC_LAST(a1, r1, iw, ws, 0);
}
"""

_TRAJ_IFACE = r"""
CASADI_SYMBOL_EXPORT int NAME(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                              casadi_real* w, int mem) {
  return qc_roll(arg, res, iw, w);
}
CASADI_SYMBOL_EXPORT int NAME_checkout(void) { return 0; }
CASADI_SYMBOL_EXPORT void NAME_release(int mem) { }
CASADI_SYMBOL_EXPORT void NAME_incref(void) { }
CASADI_SYMBOL_EXPORT void NAME_decref(void) { }
CASADI_SYMBOL_EXPORT casadi_int NAME_n_in(void) { return 5; }
CASADI_SYMBOL_EXPORT casadi_int NAME_n_out(void) { return 2; }
CASADI_SYMBOL_EXPORT casadi_real NAME_default_in(casadi_int i) { return 0; }
CASADI_SYMBOL_EXPORT const char* NAME_name_in(casadi_int i) {
  static const char* names[5] = {NAMES_IN};
  return i >= 0 && i < 5 ? names[i] : 0;
}
CASADI_SYMBOL_EXPORT const char* NAME_name_out(casadi_int i) {
  static const char* names[2] = {NAMES_OUT};
  return i >= 0 && i < 2 ? names[i] : 0;
}
CASADI_SYMBOL_EXPORT const casadi_int* NAME_sparsity_in(casadi_int i) {
  static const casadi_int sp[5][3] = {SP_IN};
  return i >= 0 && i < 5 ? sp[i] : 0;
}
CASADI_SYMBOL_EXPORT const casadi_int* NAME_sparsity_out(casadi_int i) {
  static const casadi_int sp[2][3] = {SP_OUT};
  return i >= 0 && i < 2 ? sp[i] : 0;
}
CASADI_SYMBOL_EXPORT int NAME_work(casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw,
                                   casadi_int *sz_w) {
  if (sz_arg) *sz_arg = SZ_ARG;
  if (sz_res) *sz_res = SZ_RES;
  if (sz_iw) *sz_iw = SZ_IW;
  if (sz_w) *sz_w = SZ_W;
  return 0;
}
"""


_TRAJ_CHUNK = 4096
"""Doubles of time-only values the split trajectory loop computes ahead (32 KiB)."""


def _reciprocals(f: ca.Function, args, first):
    """The outputs of the SX Function ``f`` at ``args``, divisions by time-only values as products.

    ``a / b`` with ``b`` time-only and ``a`` not becomes ``a * r``, ``r`` a
    new symbol standing for ``1 / b`` (one per ``b``); every other
    operation is rebuilt as it is.  An input entry is state-dependent if it
    is entry ``i < first[1]`` of input ``first[0]`` (the state, its sample
    index excepted).  ``a * (1 / b)`` and ``a / b`` differ by at most about
    one unit in the last place.

    Returns ``(outputs, r, 1 / b)``: the rebuilt outputs and the new symbols
    with the reciprocals they stand for (time-only expressions).
    """
    OP_INPUT, OP_OUTPUT, OP_CONST, OP_DIV = ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_DIV
    outs = [ca.SX.zeros(f.sparsity_out(i)) for i in range(f.n_out())]
    w: dict = {}  # work index -> (expression, time-only?)
    recip: dict = {}  # element hash of b -> (r, 1 / b)
    for i in range(f.n_instructions()):
        op, a, o = f.instruction_id(i), f.instruction_input(i), f.instruction_output(i)
        if op == OP_INPUT:
            w[o[0]] = (args[a[0]][a[1]], not (a[0] == first[0] and a[1] < first[1]))
        elif op == OP_OUTPUT:
            outs[o[0]][o[1]] = w[a[0]][0]
        elif op == OP_CONST:
            w[o[0]] = (ca.SX(f.instruction_constant(i)), True)
        elif len(a) == 1:
            x = w[a[0]]
            w[o[0]] = (ca.SX.unary(op, x[0]), x[1])
        elif len(a) != 2 or len(o) != 1:
            raise NotImplementedError(f"_reciprocals: operation {op} of {f.name()}")
        else:
            x, y = w[a[0]], w[a[1]]
            if op == OP_DIV and y[1] and not x[1]:
                key = y[0].element_hash()
                if key not in recip:
                    recip[key] = (ca.SX.sym(f"qc_r{len(recip)}"), 1 / y[0])
                w[o[0]] = (x[0] * recip[key][0], False)
            else:
                w[o[0]] = (ca.SX.binary(op, x[0], y[0]), x[1] and y[1])
    r = [v[0] for v in recip.values()]
    return outs, r, [v[1] for v in recip.values()]


def _split_step(z, z_next, y, consts, name):
    """The trajectory step split into its time-only part and the rest, or ``None``.

    The subexpressions of ``(z_next, y)`` that depend on the sample index
    (the last entry of ``z``) and the loop constants only (the references
    and their derivatives, the disturbances, the sample times, ``1/Ixx``...)
    are extracted (``extract_parametric``).  Returns ``(pre, lanes, body)``:
    ``pre([idx; k; p; pc; s]) -> w`` (an SX Function), its C code on
    :data:`_LANES` samples at once (:func:`quadctl._compile.lane_source`:
    ``static void <name>_pre(const vd*, vd*)``), and ``body(z, w, k, p, pc,
    s) -> (z_next, y)``.  ``None`` if nothing is time-only or an operation
    cannot be rebuilt or written as lane code (then the loop runs ``step``
    as it is).
    """
    nz = z.shape[0]
    k, p, pc, s = consts
    par = ca.vertcat(z[nz - 1], k, p, pc, s)
    step = ca.Function("qc_split", [z, k, p, pc, s], [ca.vertcat(z_next, y)])
    try:
        outs, rsym, rexpr = _reciprocals(step, [z, k, p, pc, s], (0, nz - 1))
    except NotImplementedError:
        return None
    body, wsym, wexpr = ca.extract_parametric(ca.cse(outs[0]), par)
    wsym, wexpr = ca.vertcat(*wsym, *rsym), ca.vertcat(*wexpr, *rexpr)
    if not wsym.shape[0]:
        return None
    pin = ca.SX.sym("pin", par.shape[0])
    pre = ca.Function(f"{name}_pre", [pin], [ca.substitute(wexpr, par, pin)])
    try:
        lanes = _compile.lane_source(pre, f"{name}_pre", _LANES)
    except NotImplementedError:
        return None
    n = z_next.shape[0]
    body_f = ca.Function(f"{name}_body", [z, wsym, k, p, pc, s], [body[:n], body[n:]])
    return pre, lanes, body_f


def _traj_source(traj: ca.Function, step: ca.Function, out: ca.Function, last: ca.Function,
                 N: int, split=None) -> str:
    """C source of ``traj`` (the trajectory roll) as one loop over ``step``.

    ``traj(z0, k, p, pc, s) -> (Z, Y)`` (dense vector inputs) with ``Z[:, 0]
    = z0``, ``Z[:, i+1], Y[:, i] = step(Z[:, i], k, p, pc, s)`` for ``i < N -
    1``, then, ``zN`` the state after ``N`` steps, ``Y[:, N] = out(zN)``
    and ``Z[:, N] = last(zN)``: the numbers of CasADi's ``mapaccum`` roll of
    the same Functions (their code is CasADi's, compiled the same way),
    without its per-step copies of the broadcast loop constants and of the
    samples through each level of its nested rolls.

    With ``split`` (:func:`_split_step`) each step is ``body(z, pre(idx,
    ...), ...)``, the time-only values ``pre`` computed ahead for a chunk
    of samples, :data:`_LANES` samples at a time in SIMD lanes (a run whose
    index stopped advancing, frozen at a rejected step, gets those of its
    own sample).  The same operations as ``step``, so the numbers agree
    with it to rounding (a product and a sum fused into one FMA on one
    side of the split and not on the other).
    """
    name = traj.name()
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    nz, ny = step.nnz_out(0), step.nnz_out(1)
    run = step if split is None else split[2]
    sub = (run, out, last)
    for f in sub:
        gen.add(f)
    defs = {"QC_N": N, "QC_NZ": nz, "QC_NY": ny, "QC_STEP": run.name(), "QC_OUT": out.name(),
            "QC_LAST": last.name()}
    extra = 0
    loop = _TRAJ_LOOP
    if split is not None:
        pre = split[0]
        nw, npin = pre.nnz_out(0), pre.nnz_in(0)
        chunk = max(_LANES, _LANES * min(_TRAJ_CHUNK // (_LANES * nw), -(-N // _LANES)))
        defs.update({"QC_NW": nw, "QC_NPIN": npin, "QC_CH": chunk, "QC_PRE": pre.name(),
                     "QC_NK": traj.nnz_in(1), "QC_NP": traj.nnz_in(2),
                     "QC_NPC": traj.nnz_in(3), "QC_NS": traj.nnz_in(4)})
        extra = chunk * nw + nw
        loop = _TRAJ_LOOP_SPLIT
    iface = _TRAJ_IFACE
    for key, val in (
            ("NAMES_IN", ", ".join(f'"{traj.name_in(i)}"' for i in range(5))),
            ("NAMES_OUT", ", ".join(f'"{traj.name_out(i)}"' for i in range(2))),
            ("SP_IN", ", ".join(f"{{{traj.nnz_in(i)}, 1, 1}}" for i in range(5))),
            ("SP_OUT", f"{{{nz}, {N + 1}, 1}}, {{{ny}, {N + 1}, 1}}"),
            ("SZ_ARG", 5 + max(f.sz_arg() for f in sub)),
            ("SZ_RES", 2 + max(f.sz_res() for f in sub)),
            ("SZ_IW", max(f.sz_iw() for f in sub)),
            ("SZ_W", 2 * nz + ny + extra + max(f.sz_w() for f in sub)),
            ("NAME", name)):
        iface = iface.replace(key, str(val))
    lanes = "" if split is None else split[1]
    return (_direct_helpers(gen.dump()) + lanes
            + "".join(f"#define {k} {v}\n" for k, v in defs.items()) + loop + iface)


def _direct_helpers(src: str) -> str:
    """CasADi's C with its scalar helpers ``fmax``, ``fmin``, ``sq`` and ``fabs`` inlined.

    CasADi's scalar helpers are global functions (called through the PLT in
    a shared library, and not inlined), and its ``fmax``/``fmin`` call
    libm's.  Here they are ``static inline`` functions the compiler inlines
    like an operator: ``fmax``/``fmin`` compare in place with glibc's
    results (``x > y`` (``<``) or ``y`` NaN gives ``x``, otherwise ``y``:
    the larger or smaller number, the number when the other is NaN, ``y``
    of two equal ones, so ``fmax(-0., 0.)`` is ``0.`` and ``fmax(0., -0.)``
    is ``-0.``), ``sq(x)`` is ``x*x`` and ``fabs`` is C's.  Inlined, a
    product next to a sum can fuse into one FMA, so the numbers agree with
    CasADi's own C to rounding.
    """
    bodies = {"casadi_fmax": "return (x > y || y != y) ? x : y;",
              "casadi_fmin": "return (x < y || y != y) ? x : y;",
              "casadi_sq": "return x*x;",
              "casadi_fabs": "return fabs(x);"}
    lines = src.split("\n")
    out, i = [], 0
    while i < len(lines):
        ln = lines[i]
        hit = next((k for k in bodies if ln.startswith(f"casadi_real {k}(")), None)
        if hit is None:
            out.append(ln)
            i += 1
            continue
        while not lines[i].rstrip() == "}" and not lines[i].rstrip().endswith(";}"):
            i += 1              # the helper's definition, up to its closing brace
        args = ln[ln.index("("):ln.index(")") + 1]
        out.append(f"static inline casadi_real {hit}{args} {{ {bodies[hit]} }}")
        i += 1
    return "\n".join(out)


_BUFFERS = threading.local()


def _call(f: ca.Function, args, res_shapes):
    """Evaluate ``f`` on numpy buffers without DM conversions.

    CasADi matrices are column-major, so an ``(n, m)`` CasADi argument is a
    C-contiguous numpy array of shape ``(m, n)``.
    """
    # a FunctionBuffer holds the work memory: reuse it (one per thread and Function)
    cache = _BUFFERS.__dict__.setdefault("cache", {})
    entry = cache.get(id(f))
    if entry is None or entry[0] is not f:
        entry = cache[id(f)] = (f, *f.buffer())
    _, buf, run = entry
    keep = [np.ascontiguousarray(a, dtype=float) for a in args]
    for i, a in enumerate(keep):
        buf.set_arg(i, memoryview(a))
    res = [np.empty(sh) for sh in res_shapes]
    for i, r in enumerate(res):
        buf.set_res(i, memoryview(r))
    run()
    return res


call_function = _call
"""Internal API for the packages that build rolls on the closed loop (campaigns):
:func:`_call` under a name of its own."""
carried_step = _carried_step
"""Internal API (campaigns): :func:`_carried_step`."""
finite_rule = _finite
"""Internal API (campaigns): :func:`_finite`, the finiteness rule."""

_CACHE: dict = {}
"""Rolled closed loops by structure (see :func:`closed_loop`)."""

_FIELDS: dict = {}
"""Closed-loop vector fields by model and controller structure."""


def clear_cache() -> None:
    """Forget the closed loops built in this process (the compiled code on disk stays).

    The next :func:`closed_loop` of each structure builds its expressions
    again and loads the compiled code from the disk cache.

    Examples
    --------
    >>> clear_cache()
    """
    _CACHE.clear()
    _FIELDS.clear()


class _Field:
    """The closed-loop vector field with symbolic references and disturbance."""

    def __init__(self, model: QuadrotorModel, controller: Controller):
        nx, nc = model.nx, controller.n_states
        x = ca.SX.sym("x", nx)
        xc = ca.SX.sym("xc", nc)
        R = ca.SX.sym("R", len(REF_CHANNELS), _ORDERS)
        k = ca.SX.sym("k", len(controller.gains_type.names()))
        p = ca.SX.sym("p", model.np)
        pc = ca.SX.sym("pc", model.np)
        d = ca.SX.sym("d", len(DISTURBANCE_NAMES))
        u_cmd, xcd, uh, _, _, _, xdot = _compose(model, controller, x, xc, R, k, p, pc, d)
        z = ca.vertcat(x, xc)
        F = ca.substitute(ca.vertcat(xdot, xcd), uh, u_cmd)
        r = ca.vec(R)
        self.F = ca.Function("qc_closed_loop", [z, r, k, p, pc, d], [F],
                             ["z", "r", "k", "p", "pc", "d"], ["zdot"])
        self.J = ca.Function("qc_closed_loop_jac", [z, r, k, p, pc, d],
                             [F, ca.jacobian(F, z), ca.jacobian(F, r), ca.jacobian(F, d)],
                             ["z", "r", "k", "p", "pc", "d"], ["zdot", "A", "B", "Bd"])


class ClosedLoop:
    """A model and a controller in closed loop (see the module docstring).

    Building one is cheap after the first of its structure: the symbolic
    expressions and the rolled, compiled Functions are cached by
    structure (:func:`closed_loop`), while the object itself holds the
    numbers of this loop (the controller's gains, the scenario, the cost).

    Parameters
    ----------
    model : QuadrotorModel
        The plant (and the controller's design model).
    controller : Controller
        The control law; its gains are the default of :meth:`linearize`,
        :meth:`equilibrium` and :meth:`as_iosystem` (the rolled Functions
        take gains as an input ``k``).
    scenario : Scenario, optional
        Gives the structure of the references and disturbances, ``dt`` and
        the horizon of the RK4 rolls (its numbers are the input ``s``, see
        :meth:`scenario_vector`), the default plant parameters and the
        default operating reference.  Without one, only the vector field
        (:attr:`field`, :meth:`linearize`, :meth:`as_iosystem`) is available.
    cost : Cost or str, optional
        Running cost of the rolls (default ``"thesis"``, eq 5.1 integrated);
        only its kind shapes the code, the weights are in ``s``.
    backend : {"auto", "c", "vm"}
        ``"auto"``: compile the rolls to C where a compiler works, else
        CasADi's VM.

    Attributes
    ----------
    model, controller, scenario, cost
        As given (``cost`` as a :class:`~quadctl.costs.Cost`).
    field : casadi.Function
        The closed-loop vector field ``field(z, r, k, p, pc, d) -> zdot``
        with ``z = [x, xc]`` and ``r`` the references in
        :attr:`reference_names` order.
    state_names : tuple of str
        The plant's then the controller's state names: the states of
        :meth:`linearize` and :meth:`as_iosystem`.
    reference_names : tuple of str
        The reference inputs ``r``: ``ref_phi .. ref_y`` (values), then
        ``ref_phi_d1 .. ref_y_d1`` (first derivatives), and so on up to
        the derivatives of order ``RefView.ORDERS - 1`` that the laws read.
    traj : casadi.Function
        ``traj(z0, k, p, pc, s) -> (Z, Y)``: augmented states and outputs at
        each of the ``N + 1`` samples (compiled on first use).
    final : casadi.Function
        ``final(z0, k, p, pc, s) -> zN`` (compiled on first use).
    step : casadi.Function
        One RK4 step ``step(z, k, p, pc, s) -> (z_next, y)``.
    ode : casadi.Function
        The rolled vector field ``ode(t, [x, xc, q], k, p, pc, s)`` with the
        scenario's references and disturbances and the running cost ``q``.
    backend : str
        ``"c"`` or ``"vm"``.
    dt : float
        Step [s].
    N : int
        Number of steps.
    nx, nc : int
        Numbers of plant and controller states.
    nz, ny, ns : int
        Sizes of the augmented state ``[x, xc, cost, alive, step index]``,
        of the outputs ``y`` per sample and of the scenario vector ``s``.

    Examples
    --------
    >>> import quadctl as qc
    >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID.preset("apso"))
    >>> cl.state_names[-4:], cl.reference_names[:2], cl.reference_names[6]
    (('int_phi', 'int_theta', 'int_psi', 'int_z'), ('ref_phi', 'ref_theta'), 'ref_phi_d1')
    >>> sys = cl.linearize({"altitude": 4.0})           # about hover at z = 4 m
    >>> poles = sys.poles()
    >>> int((abs(poles) < 1e-9).sum()), bool((poles.real[abs(poles) >= 1e-9] < 0).all())
    (4, True)

    The four poles at zero are the uncontrolled ``x, dx, y, dy``; the
    loops of roll, pitch, yaw and altitude are stable.
    """

    def __init__(self, model: QuadrotorModel, controller: Controller, scenario=None, cost=None,
                 backend: str = "auto"):
        check_model_controller(model, controller)
        if scenario is not None and not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario or None, got {type(scenario).__name__}")
        if backend not in ("auto", "c", "vm"):
            raise ValueError(f"backend must be 'auto', 'c' or 'vm', got {backend!r}")
        self.model, self.controller, self.scenario = model, controller, scenario
        self.cost = get_cost(cost if cost is not None else "thesis")
        self._backend = backend
        self.nx, self.nc = model.nx, controller.n_states
        self._rolled = None
        if scenario is not None:
            key = (_model_key(model), controller.structure_key(), scenario.structure_key(),
                   scenario.dt, scenario.n_steps, self.cost.kind, backend)
            rolled = _CACHE.get(key)
            if rolled is None:
                rolled = _CACHE[key] = _Rolled(model, controller, scenario, self.cost, backend)
            self._rolled = rolled

    def __getattr__(self, name):
        # the rolled Functions and their sizes (documented on the class)
        if name.startswith("__") or name == "_rolled":
            raise AttributeError(name)
        rolled = self.__dict__.get("_rolled")
        if rolled is None:
            raise AttributeError(f"{name!r}: this closed loop has no scenario (only the vector "
                                 f"field); build it with closed_loop(model, controller, scenario)")
        return getattr(rolled, name)

    def __repr__(self):
        sc = f", scenario {self.scenario.name!r}" if self.scenario is not None else ""
        return (f"<ClosedLoop {type(self.controller).__name__} on {self.model.actuation} "
                f"model{sc}>")

    # -- the vector field ------------------------------------------------------
    @property
    def _field(self) -> _Field:
        key = (_model_key(self.model), self.controller.structure_key())
        f = _FIELDS.get(key)
        if f is None:
            f = _FIELDS[key] = _Field(self.model, self.controller)
        return f

    @property
    def field(self) -> ca.Function:
        """``field(z, r, k, p, pc, d) -> zdot``: the closed-loop vector field."""
        return self._field.F

    @cached_property
    def state_names(self) -> tuple:
        """Plant then controller state names."""
        return tuple(self.model.state_names) + tuple(self.controller.state_names)

    @cached_property
    def reference_names(self) -> tuple:
        """Reference inputs: values, then their derivatives (order 1 to
        ``RefView.ORDERS - 1``), per channel."""
        return tuple(f"ref_{c}" if o == 0 else f"ref_{c}_d{o}"
                     for o in range(_ORDERS) for c in REF_CHANNELS)

    def reference_inputs(self, t, scenario=None) -> np.ndarray:
        """The references and their derivatives of a scenario, as the inputs ``r``.

        Parameters
        ----------
        t : float or array_like
            Times [s].
        scenario : Scenario, optional
            Default: this loop's.

        Returns
        -------
        numpy.ndarray
            Shape ``(len(t), len(reference_names))``.

        Examples
        --------
        >>> import quadctl as qc
        >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15))
        >>> r = cl.reference_inputs([0.0, 10.0])
        >>> float(r[1, cl.reference_names.index("ref_z")])
        4.0
        """
        scenario = self._scenario(scenario)
        t = np.atleast_1d(np.asarray(t, float))
        return np.stack([np.atleast_1d(scenario.references[c](t, o)) * np.ones_like(t)
                         for o in range(_ORDERS) for c in REF_CHANNELS], axis=1)

    def _scenario(self, scenario):
        scenario = self.scenario if scenario is None else scenario
        if not isinstance(scenario, Scenario):
            raise TypeError("a scenario is needed (this closed loop has none): pass "
                            f"scenario=..., got {type(scenario).__name__}")
        return scenario

    # -- numbers of the vector field ------------------------------------------------
    def _numbers(self, gains, params, d):
        """(k, p, pc, d, QuadrotorParams) vectors for the vector field."""
        K = gain_matrix(self.controller, gains)
        if len(K) != 1:
            raise ValueError(f"gains: one gain set expected, got {len(K)}")
        plist = param_list(self.model, self.scenario, params)
        if len(plist) != 1:
            raise ValueError(f"params: one parameter set expected, got {len(plist)}")
        dv = named_vector(d, np.zeros(len(DISTURBANCE_NAMES)), DISTURBANCE_NAMES, "d_op")
        return K[0], plist[0].to_vector(), self.model.params.to_vector(), dv, plist[0]

    def _reference_vector(self, r) -> np.ndarray:
        """``r`` from None (the scenario's final references, or zeros), a
        mapping (channel names, aliases or reference names) or an array of
        6 values or all reference inputs."""
        names = self.reference_names
        nr = len(REF_CHANNELS)
        if r is None:
            v = np.zeros(len(names))
            if self.scenario is not None:
                v[:nr] = self.reference_inputs(self.scenario.t_final)[0, :nr]
            return v
        if isinstance(r, Mapping):
            v = np.zeros(len(names))
            rest = {}
            for key, val in r.items():
                try:
                    c = _channel(key).state
                except (ValueError, TypeError):
                    rest[key] = val
                    continue
                i = REF_CHANNELS.index(c)
                vals = np.atleast_1d(np.asarray(val, dtype=float))
                if vals.ndim != 1 or not 1 <= vals.size <= _ORDERS:
                    raise ValueError(f"r_op[{key!r}] must be a value or up to {_ORDERS} "
                                     f"values (derivatives), got {val!r}")
                for o, x in enumerate(vals):
                    v[o * nr + i] = x
            return named_vector(rest, v, names, "r_op") if rest else \
                named_vector(v, v, names, "r_op")
        a = np.asarray(r, dtype=float).ravel() if not isinstance(r, str) else None
        if a is not None and a.size == nr:
            a = np.concatenate([a, np.zeros(len(names) - nr)])
        return named_vector(a if a is not None else r, np.zeros(len(names)), names, "r_op")

    def equilibrium(self, r_op=None, *, gains=None, params=None, d_op=None) -> np.ndarray:
        """The closed loop's equilibrium at constant references.

        The plant holds the reference values (rates zero; rotor speeds, if
        they are states, and the controller states such as integrators
        solved by Newton's method so that the vector field vanishes).

        Parameters
        ----------
        r_op : mapping or array_like, optional
            Operating references: a dict channel (name or alias) -> value,
            or reference name -> value, or an array of the 6 reference
            values or of all :attr:`reference_names`.  Default: the
            scenario's final references, or zero.
        gains : Gains, dict or array_like, optional
            Default: the controller's gains.
        params : QuadrotorParams, optional
            Plant parameters (default: the scenario's, else the model's).
        d_op : mapping or array_like, optional
            Constant disturbance ``fx .. tz`` [N, N m] (default zero).

        Returns
        -------
        numpy.ndarray
            ``z_eq``, shape ``(nx + nc,)`` in :attr:`state_names` order.

        Raises
        ------
        ValueError
            If no equilibrium exists there (e.g. a nonzero roll reference, or
            derivatives of the references that are not zero).

        Examples
        --------
        >>> import quadctl as qc
        >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID())
        >>> z = cl.equilibrium({"z": 2.0})
        >>> float(z[cl.state_names.index("z")]), float(z[cl.state_names.index("dz")])
        (2.0, 0.0)
        """
        r = self._reference_vector(r_op)
        k, p, pc, d, pobj = self._numbers(gains, params, d_op)
        model, nx, nc = self.model, self.nx, self.nc
        x = np.asarray(model.hover_state(0.0, params=pobj), dtype=float)
        for i, c in enumerate(REF_CHANNELS):
            x[model.state_names.index(c)] = r[i]
        z = np.r_[x, np.zeros(nc)]
        rigid = len(STATE_NAMES)
        free = [i for i in range(nx + nc) if i >= rigid]
        J = self._field.J
        scale = max(1.0, pobj.mass * pobj.g)
        if free:
            for _ in range(30):
                Fv, Jz = (np.array(v, dtype=float) for v in J(z, r, k, p, pc, d)[:2])
                Fv = Fv.ravel()
                if np.linalg.norm(Fv) < 1e-12 * scale:
                    break
                if not (np.isfinite(Fv).all() and np.isfinite(Jz[:, free]).all()):
                    raise ValueError("ClosedLoop.equilibrium: the vector field or its Jacobian "
                                     "is not finite on the way to the equilibrium at these "
                                     "references (a NaN/inf in the model or the law)")
                step = np.linalg.lstsq(Jz[:, free], -Fv, rcond=None)[0]
                z[free] = z[free] + step
                if np.linalg.norm(step) < 1e-14 * max(1.0, np.linalg.norm(z[free])):
                    break
        res = float(np.linalg.norm(np.array(self.field(z, r, k, p, pc, d), dtype=float)))
        if not res <= 1e-6 * scale:
            raise ValueError(
                f"the closed loop has no equilibrium at these references (residual "
                f"{res:.3g}): an equilibrium needs hover (zero roll and pitch references, "
                f"zero reference derivatives) and controller states that can hold it")
        return z

    def linearize(self, r_op=None, z_op=None, *, gains=None, params=None, d_op=None,
                  disturbances: bool = False):
        """Jacobian linearization of the whole closed loop (plant and law).

        ``dz' = A dz + B dr (+ Bd dd)`` in deviation variables about
        ``(z_op, r_op, d_op)``, with CasADi's exact derivatives of
        :attr:`field`.

        Parameters
        ----------
        r_op : mapping or array_like, optional
            Operating references, as :meth:`equilibrium`.
        z_op : mapping or array_like, optional
            Operating state (plant then controller states, or a dict
            state name -> value).  Default: :meth:`equilibrium` at ``r_op``.
        gains, params, d_op
            As :meth:`equilibrium`.
        disturbances : bool
            Also return the disturbance inputs ``fx .. tz`` (after the
            references).

        Returns
        -------
        control.StateSpace
            States and outputs :attr:`state_names` (``C = I``, ``D = 0``),
            inputs :attr:`reference_names` (plus the disturbance names),
            named ``"closed_loop_lin"``.

        Examples
        --------
        >>> import quadctl as qc
        >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID())
        >>> sys = cl.linearize()
        >>> sys.nstates, sys.ninputs == len(cl.reference_names), sys.input_labels[3]
        (16, True, 'ref_z')
        """
        import control

        if not isinstance(disturbances, bool):
            raise TypeError(f"disturbances must be a bool, got {disturbances!r}")
        r = self._reference_vector(r_op)
        k, p, pc, d, _ = self._numbers(gains, params, d_op)
        if z_op is None:
            z = self.equilibrium(r, gains=gains, params=params, d_op=d_op)
        else:
            z = named_vector(z_op, np.zeros(self.nx + self.nc), self.state_names, "z_op")
        _, A, B, Bd = (np.array(v, dtype=float) for v in self._field.J(z, r, k, p, pc, d))
        for name, M, cols in (("A", A, self.state_names), ("B", B, self.reference_names),
                              ("Bd", Bd, DISTURBANCE_NAMES)):
            bad = ~np.isfinite(M)
            if bad.any():  # never hand on a NaN Jacobian (poles, SVDs fail far from here)
                i, j = (int(v) for v in np.argwhere(bad)[0])
                raise ValueError(
                    f"ClosedLoop.linearize: the Jacobian {name} is not finite at this operating "
                    f"point ({int(bad.sum())} entries; d {self.state_names[i]}' / d {cols[j]} "
                    f"is {float(M[i, j])!r}); choose an operating point where the closed loop "
                    f"is differentiable")
        inputs = list(self.reference_names)
        if disturbances:
            B = np.hstack([B, Bd])
            inputs += list(DISTURBANCE_NAMES)
        names = list(self.state_names)
        return control.ss(A, B, np.eye(len(names)), np.zeros((len(names), len(inputs))),
                          states=names, inputs=inputs, outputs=names, name="closed_loop_lin")

    def as_iosystem(self, gains=None, params=None, *, disturbances: bool = False, name=None,
                    **kw):
        """The closed loop as a python-control ``NonlinearIOSystem``.

        Its update function evaluates :attr:`field`.  Inputs are the
        references and their derivatives (:attr:`reference_names`, plus the
        disturbances ``fx .. tz`` if asked for), states and outputs the
        plant's and the controller's (:attr:`state_names`).  The gains and
        the plant parameters are python-control ``params`` (keyed by gain
        name and :data:`~quadctl.params.PARAM_NAMES`), so
        ``control.input_output_response(sys, ..., params={"mass": 0.55})``
        simulates another mass without rebuilding; the controller believes
        in the model's nominal parameters, as in :func:`~quadctl.simulate`.

        Parameters
        ----------
        gains : Gains, dict or array_like, optional
            Default gains (the controller's).
        params : QuadrotorParams, optional
            Default plant parameters (the scenario's, else the model's).
        disturbances : bool
            Add the disturbance inputs.
        name : str, optional
            System name (default ``"closed_loop"``).
        **kw
            Passed to :func:`control.nlsys`.

        Returns
        -------
        control.NonlinearIOSystem

        Examples
        --------
        >>> import numpy as np, control as ct, quadctl as qc
        >>> sc = qc.Scenario.tilt(15, t_final=1.0)
        >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID.preset("apso"), sc)
        >>> sys = cl.as_iosystem()
        >>> sys.ninputs == len(cl.reference_names), sys.nstates
        (True, 16)
        >>> t = np.linspace(0, 1, 101)
        >>> x0 = np.r_[sc.initial_state(), np.zeros(4)]
        >>> resp = ct.input_output_response(sys, t, cl.reference_inputs(t).T, x0,
        ...                                 solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10})
        >>> r = qc.simulate(cl.model, cl.controller, sc)
        >>> bool(abs(resp.outputs[0, -1] - r["phi"][-1]) < 1e-4)
        True
        """
        import control

        if not isinstance(disturbances, bool):
            raise TypeError(f"disturbances must be a bool, got {disturbances!r}")
        k, p, pc, _, _ = self._numbers(gains, params, None)
        gnames = self.controller.gains_type.names()
        clash = set(gnames) & set(PARAM_NAMES)
        if clash:  # pragma: no cover - a gains class would have to reuse a parameter name
            raise ValueError(f"gain names {sorted(clash)} are also plant parameter names")
        defaults = dict(zip(gnames, (float(v) for v in k)))
        defaults.update(zip(PARAM_NAMES, (float(v) for v in p)))
        F = self.field
        nr, nd = len(self.reference_names), len(DISTURBANCE_NAMES)
        zeros_d = np.zeros(nd)

        def _vectors(prm):
            if not prm:
                return k, p
            unknown = set(prm) - set(defaults)
            if unknown:
                raise ValueError(f"params: unknown name(s) {sorted(unknown)}; expected gain "
                                 f"names {list(gnames)} or plant parameters")
            return (np.array([float(prm.get(n, defaults[n])) for n in gnames]),
                    np.array([float(prm.get(n, defaults[n])) for n in PARAM_NAMES]))

        def updfcn(t, z, u, prm):
            u = np.asarray(u, dtype=float).ravel()
            kv, pv = _vectors(prm)
            dv = u[nr:nr + nd] if disturbances else zeros_d
            return np.asarray(F(np.asarray(z, dtype=float).ravel(), u[:nr], kv, pv, pc, dv)
                              ).ravel()

        def outfcn(t, z, u, prm):
            return np.asarray(z, dtype=float).ravel()

        names = list(self.state_names)
        inputs = list(self.reference_names) + (list(DISTURBANCE_NAMES) if disturbances else [])
        return control.nlsys(updfcn, outfcn, states=names, inputs=inputs, outputs=names,
                             params=defaults, name=name or "closed_loop", **kw)


def closed_loop(model, controller, scenario=None, cost=None, backend="auto") -> ClosedLoop:
    """The :class:`ClosedLoop` of a model and a controller (for a scenario).

    The expensive parts are cached by structure: the key holds only what
    changes the expressions -- the model's actuation, fidelity and actuator
    options, the controller's
    :meth:`~quadctl.controllers.base.Controller.structure_key`, the
    scenario's :meth:`~quadctl.scenarios.Scenario.structure_key`, ``dt``,
    the number of steps, the cost's kind and the backend.  Gains, plant
    parameters, setpoints, disturbance sizes and cost weights are inputs of
    the compiled loop, so any of them reuses it.

    Parameters
    ----------
    model : QuadrotorModel
        The plant (and the controller's design model).
    controller : Controller
        The control law.
    scenario : Scenario, optional
        Gives the structure of the references and disturbances, ``dt`` [s]
        and the horizon of the simulation rolls; without one, the loop
        offers its vector field, linearization and python-control system.
    cost : Cost or str, optional
        Running cost (default ``"thesis"``, eq 5.1 integrated); only its
        kind shapes the code.
    backend : {"auto", "c", "vm"}
        Compiled C (cached on disk), or CasADi's VM.

    Returns
    -------
    ClosedLoop

    Examples
    --------
    >>> import quadctl as qc
    >>> cl = qc.closed_loop(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0))
    >>> cl.N, cl.nx, cl.nc, cl.backend in ("c", "vm")
    (1000, 12, 4, True)
    >>> cl.step is qc.closed_loop(qc.QuadrotorModel(), qc.PID.preset("pso"),
    ...                           qc.Scenario.tilt(55, t_final=1.0)).step   # same structure
    True
    """
    return ClosedLoop(model, controller, scenario, cost, backend)
