"""One RK4 step of a composed closed loop, with the finiteness rule.

:func:`rk4_step` turns a :class:`~quadctl.stages.Composition` into the
step the rolls integrate: ``z_next = step(z)`` on the rolled state ``z =
[states..., alive, step]`` (the stages' states, the alive flag and the
sample index), with every step checked (see :mod:`quadctl.simulation`):
sample ``k`` is bad if its state is not finite or out of range (an entry
beyond ``1e10`` or outside the bounds), or its checked signals (command,
reference values, disturbance) or the vector field there are not finite.
The step from sample ``k`` is accepted if sample ``k`` is good and the new
state is good; a rejected step freezes the run at sample ``k`` and sets
``alive`` to 0 (the new state was bad) or -1 (sample ``k`` itself was).
The last sample, which no step follows, gets the same test of itself once,
``z_last``.

Discrete states (:attr:`quadctl.stages.Stage.discrete`: a digital law's
integrators, a delay line) are replaced at the sample by their update, read
from the sample's values; the continuous states are integrated from the
sample with every held write held over the step.

The step is built for every state, or for the states a cost can see
(``keep``: the others are dropped and held at zero, which needs that they
do not influence the kept ones).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
from ..layout import Layout
from ..stages import GROUPS, Composition

__all__ = ["Step", "rk4_step", "finite", "BIG", "needed_states"]

BIG = 1e10
"""A state entry beyond this magnitude makes a sample bad."""


def finite(*parts):
    """1 where every entry of the expressions ``parts`` is finite (the finiteness rule).

    A sum is NaN or inf as soon as one term is, and ``|NaN| < inf`` is
    false, so one comparison of the summed entries tests every entry
    (``mmax`` and ``fmax`` skip NaN, and CasADi simplifies ``v == v`` and
    ``v - v`` away, so neither can test finiteness).

    Examples
    --------
    >>> x = ca.SX.sym("x", 2)
    >>> f = ca.Function("f", [x], [finite(x)])
    >>> float(f([1.0, 2.0])), float(f([1.0, float("nan")]))
    (1.0, 0.0)
    """
    return ca.fabs(sum(ca.sum1(ca.vec(v)) for v in parts)) < math.inf


@dataclass(frozen=True, eq=False)
class Step:
    """One RK4 step of a closed loop as SX expressions.

    Attributes
    ----------
    z : casadi.SX
        The rolled state, laid out as :attr:`state`.
    numbers : tuple of casadi.SX
        The number groups ``(k, p, pc, s)``.
    z_next : casadi.SX
        The state after the step (the finiteness rule applied).
    z_last : casadi.SX
        ``z`` with the test of its own sample (for the last sample).
    y : casadi.SX or None
        The outputs of the sample ``z``, laid out as :attr:`outputs`.
    state : Layout
        Blocks of the kept states, then ``alive`` and ``step``.
    outputs : Layout or None
    kept : tuple of int
        The positions of the kept states in the composition's state vector.
    """

    z: object
    numbers: tuple
    z_next: object
    z_last: object
    y: object
    state: Layout
    outputs: object
    kept: tuple

    @property
    def alive(self) -> int:
        """Position of the alive flag in :attr:`z`."""
        return self.state.index("alive")

    @property
    def index(self) -> int:
        """Position of the sample index in :attr:`z`."""
        return self.state.index("step")


def needed_states(comp: Composition, roots: Sequence[int]) -> list:
    """The states the ``roots`` depend on (through the whole closed loop), roots included.

    Found from the structural sparsity of the continuous vector field's
    Jacobian: e.g. ``x`` and ``y`` do not reach a cost of the attitude and
    the altitude.
    """
    disc = set(comp.discrete)
    rows_of = ca.vertcat(*[comp.update[i] if i in disc else comp.zdot[i]
                           for i in range(comp.z.shape[0])]) if comp.z.shape[0] else comp.zdot
    rows_of = comp.continuous(rows_of)
    try:
        dep = ca.jacobian(rows_of, comp.z).sparsity()
    except RuntimeError as exc:
        # a call of a Function without derivatives (an MPC's QP solver: CasADi 3.7 will
        # not differentiate it, where 3.8 gives its structure): the dependency by
        # sparsity propagation, which needs no derivative
        if "Derivatives cannot be calculated" not in str(exc):
            raise
        dep = ca.jacobian_sparsity(rows_of, comp.z)
    rows, cols = dep.get_triplet()
    needs: dict = {}
    for r, c in zip(rows, cols):
        needs.setdefault(r, set()).add(c)
    keep = set(roots)
    stack = list(keep)
    while stack:
        i = stack.pop()
        for j in needs.get(i, ()):
            if j not in keep:
                keep.add(j)
                stack.append(j)
    return sorted(keep)


def rk4_step(comp: Composition, *, checked: Sequence, dt, bounds,
             bounded: str = "x", outputs: Sequence | None = None,
             keep: Sequence[int] | None = None, publish=None) -> Step:
    """The RK4 step of ``comp`` with the finiteness rule.

    Parameters
    ----------
    comp : Composition
        Its sampled stages' writes are held over the step.
    checked : sequence of casadi.SX
        Signals (in the composition's terms) that must be finite at a good
        sample (the command, the reference values, the disturbance).
    dt : casadi.SX
        The step [s] (a number of the loop).
    bounds : casadi.SX
        Absolute-value bounds of the ``bounded`` block's states.
    bounded : str
        The state block the bounds are for.
    publish : (callable, sequence of int, callable), optional
        ``(publish, entries, tilt)``: the bounds are for the values
        ``publish(block)[entries]`` of the ``bounded`` block (e.g. the Euler
        angles of a quaternion), not for its entries (``bounds`` has one
        entry per value of ``publish``), and ``tilt(block)`` must be true.
        The block's entries that are not kept are zero there.
    outputs : sequence of (str, casadi.SX, entries), optional
        The per-sample outputs: block name, expression, entry names.
    keep : sequence of int, optional
        The composition's states to integrate (default all).

    Returns
    -------
    Step
    """
    t, zc = comp.t, comp.z
    nz = zc.shape[0]
    keep = list(range(nz)) if keep is None else sorted(keep)
    nk = len(keep)
    syms = tuple(comp.group(g) for g in GROUPS)
    H, n = comp.held_symbols, comp.sample
    f = ca.Function("qc_f", [t, zc, H, n, *syms], [comp.zdot[keep]])
    hv = ca.Function("qc_held", [t, zc, n, *syms], [comp.held_values])
    chk = ca.Function("qc_checked", [t, zc, H, n, *syms],
                      [ca.vertcat(*[ca.vec(c) for c in checked])])
    z = ca.SX.sym("z", nk + 2)
    zr, alive, idx = z[:nk], z[nk], z[nk + 1]
    discrete = set(comp.discrete)
    disc = [j for j, i in enumerate(keep) if i in discrete]

    def expand(v):
        fz = ca.SX.zeros(nz)
        for j, i in enumerate(keep):
            fz[i] = v[j]
        return fz

    h = dt
    tk = idx * h
    fz_k = expand(zr)
    held_k = hv(tk, fz_k, idx, *syms)  # the held values at the sample

    def F(tt, v):
        return f(tt, expand(v), held_k, idx, *syms)

    k1 = F(tk, zr)
    k2 = F(tk + h / 2, zr + h / 2 * k1)
    k3 = F(tk + h / 2, zr + h / 2 * k2)
    k4 = F(tk + h, zr + h * k3)
    zn = zr + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if disc:  # the discrete states: their update from the sample's values
        upd = ca.Function("qc_update", [t, zc, H, n, *syms], [comp.update[[keep[j] for j in disc]]])
        zd = upd(tk, fz_k, held_k, idx, *syms)
        at = {j: r for r, j in enumerate(disc)}
        zn = ca.vertcat(*[zd[at[j]] if j in at else zn[j] for j in range(nk)])
    # the kept states of the bounded block, and their bounds
    blk = comp.states[bounded]
    xi = [j for j, i in enumerate(keep) if blk.start <= i < blk.stop]
    bi = [keep[j] - blk.start for j in xi]
    sample_ok = finite(chk(tk, fz_k, held_k, idx, *syms), k1)
    next_ok = ca.logic_and(finite(zn), ca.mmax(ca.fabs(zn)) < BIG)
    if publish is not None:
        fn, entries, tilt = publish
        entries = list(entries)
        zb = expand(zn)[blk.start:blk.stop]
        next_ok = ca.logic_and(next_ok, tilt(zb))
        if entries:
            vals = fn(zb)[entries]
            next_ok = ca.logic_and(next_ok, ca.mmax(ca.fabs(vals) - bounds[entries]) < 0)
    elif xi:
        next_ok = ca.logic_and(next_ok, ca.mmax(ca.fabs(zn[xi]) - bounds[bi]) < 0)
    ok = ca.logic_and(alive > 0.5, ca.logic_and(sample_ok, next_ok))
    dead = ca.if_else(alive > 0.5, ca.if_else(sample_ok, 0.0, -1.0), alive)
    z_next = ca.if_else(ok, ca.vertcat(zn, 1.0, idx + 1), ca.vertcat(zr, dead, idx))
    z_last = ca.vertcat(zr, ca.if_else(ca.logic_and(alive > 0.5, ca.logic_not(sample_ok)),
                                       -1.0, alive), idx)
    # the rolled state's layout: the kept entries of each block
    kept = set(keep)
    blocks = []
    for b, entries in comp.states.blocks:
        s = comp.states[b]
        sub = tuple(n for i, n in zip(range(s.start, s.stop), entries) if i in kept)
        if sub:
            blocks.append((b, sub))
    state = Layout.of(blocks + [("alive", 1), ("step", 1)], name="z")
    y = out_layout = None
    if outputs:
        Y = ca.vertcat(*[ca.vec(e) for _, e, _ in outputs])
        yf = ca.Function("qc_y", [t, zc, H, n, *syms], [Y])
        y = yf(tk, fz_k, held_k, idx, *syms)
        out_layout = Layout.of([(b, tuple(n)) for b, _, n in outputs], name="y")
        both = ca.cse(ca.vertcat(z_next, y))
        z_next, y = both[:nk + 2], both[nk + 2:]
    else:
        z_next = ca.cse(z_next)
    return Step(z=z, numbers=syms, z_next=z_next, z_last=ca.cse(z_last), y=y, state=state,
                outputs=out_layout, kept=tuple(keep))

