"""What each control law costs on an embedded processor.

The thesis's future work asks "how much it is practical to develop such
controllers on embedded systems ... the capacity needed in the
microcontroller".  Because every quadctl law is one CasADi expression, its
cost can be read off exactly: :func:`embedded_cost` takes the code
:func:`quadctl.ccode.codegen` generates (the law and its controller-state
update, with the gains and model parameters as constants, as flight code
would have them; :func:`quadctl.ccode.step_function`), counts its
floating-point operations by kind, its working memory and source size, and
times one evaluation of the compiled C code on this machine.

A law whose step calls a solver (:class:`~quadctl.NMPC`: the RTI's QP) has no
fixed operation count.  For the NMPC the counts are those of the branch its
step takes when no rotor limit binds (the Riccati recursion of the QP, the
check that it keeps every rotor within its limits, the shift; the QP solver
does not run: :meth:`NMPC.riccati_function
<quadctl.controllers.mpc.NMPC.riccati_function>`), and
:attr:`EmbeddedCost.counted` says so; the time is that of its step as CasADi
generates it (:meth:`NMPC.export_c <quadctl.controllers.mpc.NMPC.export_c>`,
the QP solver inside) at hover, warm started by a few samples of the law; the
working memory is the step's, the solver's included
(:attr:`EmbeddedCost.solver_work`).  Another law that calls a Function is
timed the same way, with no counts (``flops`` None: "iterative").
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ._validate import is_int
from . import _compile
from .channels import channel
from .ccode import step_function
from .controllers.base import Controller
from .tables import Table

__all__ = ["EmbeddedCost", "embedded_cost", "embedded_table", "OP_KINDS"]

_KINDS = {
    "add/sub": ("OP_ADD", "OP_SUB", "OP_NEG", "OP_TWICE"),
    "mul": ("OP_MUL", "OP_SQ"),
    "div": ("OP_DIV", "OP_INV"),
    "sqrt": ("OP_SQRT",),
    "trig": ("OP_SIN", "OP_COS", "OP_TAN", "OP_ASIN", "OP_ACOS", "OP_ATAN", "OP_ATAN2"),
    "exp/log/pow": ("OP_EXP", "OP_LOG", "OP_POW", "OP_CONSTPOW", "OP_TANH"),
    "compare/select": ("OP_FABS", "OP_FMAX", "OP_FMIN", "OP_SIGN", "OP_IF_ELSE_ZERO", "OP_LT",
                       "OP_LE", "OP_EQ", "OP_NE", "OP_AND", "OP_OR", "OP_NOT", "OP_COPYSIGN"),
}
OP_KINDS = tuple(_KINDS) + ("other",)
"""Operation kinds counted by :func:`embedded_cost`."""
_CODE = {getattr(ca, n): kind for kind, names in _KINDS.items() for n in names if hasattr(ca, n)}
_IGNORED = {ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT, getattr(ca, "OP_PARAMETER", -1)}
_SOLVER_REPEAT = 100
"""Evaluations per timing of a law that calls a solver (at most; each takes ~0.1-1 ms)."""


@dataclass(frozen=True)
class EmbeddedCost:
    """The embedded footprint of one control law.

    Attributes
    ----------
    controller : str
        Its name.
    flops : int
        Floating-point operations per evaluation (all kinds).
    ops : dict
        Kind (:data:`OP_KINDS`) -> count.
    inputs : int
        Numbers read per evaluation (states, controller states, references).
    work : int
        Working memory of the generated code [doubles].
    c_lines : int
        Lines of the generated C function.
    time_ns : float
        Measured time of one evaluation of the compiled code on this machine
        [ns] (NaN without a C compiler).
    counted : str
        What the operation counts cover: ``"every evaluation"`` (a law that is
        one expression), ``"riccati branch"`` (the NMPC: its step when no rotor
        limit binds; the QP solver's iterations are not counted) or
        ``"iterative"`` (a law that calls a solver: no counts, ``flops`` None).
    solver_work : int
        Of ``work``, the working memory of the solver the step calls [doubles]
        (0 for a law that calls none).
    """

    controller: str
    flops: int | None
    ops: dict = field(default_factory=dict)
    inputs: int = 0
    work: int = 0
    c_lines: int = 0
    time_ns: float = float("nan")
    counted: str = "every evaluation"
    solver_work: int = 0

    def row(self) -> list:
        """The values in the column order of :func:`embedded_table` (``"iterative"``
        where a law has no fixed count)."""
        if self.flops is None:
            return [self.controller, "iterative", *["iterative"] * len(OP_KINDS),
                    self.inputs, self.work, self.c_lines, self.time_ns]
        return [self.controller, self.flops, *[self.ops.get(k, 0) for k in OP_KINDS],
                self.inputs, self.work, self.c_lines, self.time_ns]


def _law(controller, model, gains, params):
    # the Function codegen() emits: (x, xc, R) -> (u, xc_next), gains and
    # parameters built in; the reference derivatives a law does not use drop out
    return step_function(controller, model, gains=gains, params=params, name="qc_law")


def _flight_step(controller, model, gains, params):
    """The NMPC's step as it would fly: ``(x, xc, R) -> (u, xc_next)``, an MX Function
    around :meth:`~quadctl.controllers.mpc.NMPC.rti_function` (the QP solver called only
    when the Riccati step leaves the rotor limits), gains and parameters built in."""
    from .controllers.base import REF_CHANNELS, RefView

    nw = controller.n_w
    Rs = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
    preview = ca.Function("qc_law_preview", [Rs], [controller.preview(RefView(Rs))])
    x = ca.MX.sym("x", model.nx)
    xc = ca.MX.sym("xc", controller.n_states)
    R = ca.MX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
    k, pc = ca.DM(gains.to_vector()), ca.DM(params.to_vector())
    u, wn, ln, _, _ = controller.rti_function(model)(x[:12], preview(R), xc[:nw], xc[nw:],
                                                      k, pc)
    return ca.Function("qc_law_eval", [x, xc, R], [u, ca.vertcat(wn, ln)], ["x", "xc", "R"],
                       ["u", "xc_next"])


def _riccati_branch(controller, model, gains, params):
    """The NMPC's step with the Riccati branch only, one SX expression (the counts)."""
    from .controllers.base import REF_CHANNELS, RefView

    nw = controller.n_w
    x = ca.SX.sym("x", model.nx)
    xc = ca.SX.sym("xc", controller.n_states)
    R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
    k, pc = ca.SX(ca.DM(gains.to_vector())), ca.SX(ca.DM(params.to_vector()))
    u, wn, ln, _, _, ok = controller.riccati_function(model)(
        x[:12], controller.preview(RefView(R)), xc[:nw], xc[nw:], k, pc)
    # the check that the step keeps every rotor within its limits runs on every sample
    out = ca.cse(ca.vertcat(u, wn, ln, ok))
    nu = u.shape[0]
    return ca.Function("qc_law_riccati", [x, xc, R], [out[:nu], out[nu:-1], out[-1]],
                       ["x", "xc", "R"], ["u", "xc_next", "unbound"])


def _count(f) -> dict:
    ops = dict.fromkeys(OP_KINDS, 0)
    for i in range(f.n_instructions()):
        op = f.instruction_id(i)
        if op in _IGNORED:
            continue
        ops[_CODE.get(op, "other")] += 1
    return ops


def _hover_args(f, controller, params, warm):
    """Inputs of one evaluation: at 3 m (away from the ground), the rest zero; ``warm``
    (a law that calls a solver): hover there, the reference holding it, the law's state
    warm started by a few samples of the law (an NMPC's shifted solution)."""
    z = channel("altitude")
    args = [np.zeros(a.shape) for a in f.mx_in()]
    args[0][z.index] = 3.0
    if not warm:
        return args
    from .controllers.base import REF_CHANNELS

    if args[0].shape[0] > 12:
        args[0][12:] = params.hover_speed
    args[2][REF_CHANNELS.index(z.state), 0] = 3.0
    args[1] = np.asarray(controller.initial_state(args[0], {}), dtype=float)
    for _ in range(5):
        args[1] = np.asarray(f(*args)[1], dtype=float).ravel()
    return args


def _body_lines(source: str) -> int:
    """Lines of the law's own C function (closing brace aside) in CasADi's ``source``."""
    start = source.find("static int casadi_f0")
    end = source.find("\n}\n", start)
    return 0 if start < 0 or end < 0 else source[start:end].count("\n") + 1


def embedded_cost(controller: Controller, model, *, gains=None, params=None,
                  measure: bool = True, repeat: int = 20000) -> EmbeddedCost:
    """Operation counts, memory and time of one evaluation of a control law.

    Parameters
    ----------
    controller : Controller
        The law (its structure and, by default, its gains).
    model : QuadrotorModel
        The model it is designed for (actuation level and fidelity).
    gains : Gains, optional
        Default: the controller's gains.
    params : QuadrotorParams, optional
        The parameters built into the code; default: the model's.
    measure : bool
        Time the compiled code (needs a C compiler).
    repeat : int
        Evaluations per timing (one compiled loop); at most 100 for a law that
        calls a solver.

    Returns
    -------
    EmbeddedCost

    Examples
    --------
    >>> import quadctl as qc
    >>> c = embedded_cost(qc.PID(), qc.QuadrotorModel(), measure=False)
    >>> c.ops["trig"], c.flops < 100
    (2, True)
    """
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a quadctl Controller, got {type(controller).__name__}")
    if not (is_int(repeat) and repeat >= 1):
        raise ValueError(f"repeat must be a positive int, got {repeat!r}")
    repeat = int(repeat)
    from .controllers.mpc import NMPC

    g, P = gains or controller.gains, params or model.params
    f = _law(controller, model, g, P)
    counted, solver_work = "every evaluation", 0
    if not _compile.calls_a_function(f):
        ops = _count(f)
        c_lines = _body_lines(_compile.c_source(f))
    else:
        # a solver inside: no fixed count; the step is timed as CasADi generates it
        if isinstance(controller, NMPC):
            ops, counted = _count(_riccati_branch(controller, model, g, P)), "riccati branch"
            solver_work = int(controller.qp_function(model).sz_w())
            f = _flight_step(controller, model, g, P)
        else:
            ops, counted = None, "iterative"
        c_lines = _compile.c_source(f).count("\n")  # the whole file: the solver's too
        repeat = min(repeat, _SOLVER_REPEAT)
    t_ns = float("nan")
    if measure and _compile.compiler() is not None:
        ins = f.mx_in()
        loop = ca.Function("qc_law_bench", ins, list(f.map(repeat, "serial")(*ins)))
        cf = _compile.compile_function(loop)
        if cf is not None:
            args = _hover_args(f, controller, P, counted != "every evaluation")
            cf(*args)
            best = np.inf
            for _ in range(5):
                t0 = time.perf_counter()
                cf(*args)
                best = min(best, time.perf_counter() - t0)
            t_ns = best / repeat * 1e9
    return EmbeddedCost(controller=type(controller).__name__,
                        flops=None if ops is None else sum(ops.values()), ops=ops or {},
                        inputs=sum(a.numel() for a in f.mx_in()), work=int(f.sz_w()),
                        c_lines=c_lines, time_ns=t_ns, counted=counted,
                        solver_work=solver_work)


def embedded_table(laws: dict, **kwargs):
    """A comparison table of :func:`embedded_cost` for several laws.

    Parameters
    ----------
    laws : dict
        Label -> ``(controller, model)``.
    **kwargs
        Passed to :func:`embedded_cost`.

    Returns
    -------
    Table

    Examples
    --------
    >>> import quadctl as qc
    >>> t = embedded_table({"PID": (qc.PID(), qc.QuadrotorModel())}, measure=False)
    >>> t.header[:3]
    ('law', 'flops', 'add/sub')
    """
    rows, notes = [], []
    for label, (ctrl, model) in laws.items():
        c = embedded_cost(ctrl, model, **kwargs)
        r = c.row()
        r[0] = label
        rows.append(r)
        if c.counted == "riccati branch":
            notes.append(f"{label}: its step calls a QP solver, so no count is fixed; the "
                         f"operations are those of the branch it takes when no rotor limit "
                         f"binds (the Riccati recursion of the QP, the check that it keeps "
                         f"the rotors within their limits, the shift), where the solver does "
                         f"not run; work and C lines are the whole generated step's, the "
                         f"solver's included ({c.solver_work} of the {c.work} doubles); the "
                         f"time is at hover, warm started, where that branch runs.")
        elif c.counted == "iterative":
            notes.append(f"{label}: its step calls a solver (iterative: no fixed operation "
                         f"count); work, C lines and time are the whole generated step's.")
    header = ["law", "flops", *OP_KINDS, "inputs", "work", "C lines", "time per evaluation"]
    units = [""] * (len(header) - 3) + ["doubles", "", "ns"]
    return Table(header, rows, units=units, title="Embedded cost of each law",
                 caption="Gains and parameters built in as constants; operations of the "
                         "generated code after common-subexpression elimination; time of the "
                         "compiled code on this machine (n/a without a C compiler)."
                         + "".join(" " + n for n in notes), fmt=".4g")
