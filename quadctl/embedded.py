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
    """

    controller: str
    flops: int
    ops: dict = field(default_factory=dict)
    inputs: int = 0
    work: int = 0
    c_lines: int = 0
    time_ns: float = float("nan")

    def row(self) -> list:
        """The values in the column order of :func:`embedded_table`."""
        return [self.controller, self.flops, *[self.ops.get(k, 0) for k in OP_KINDS],
                self.inputs, self.work, self.c_lines, self.time_ns]


def _law(controller, model, gains, params):
    # the Function codegen() emits: (x, xc, R) -> (u, xc_next), gains and
    # parameters built in; the reference derivatives a law does not use drop out
    return step_function(controller, model, gains=gains, params=params, name="qc_law")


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
        Evaluations per timing (one compiled loop).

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
    f = _law(controller, model, gains or controller.gains, params or model.params)
    ops = dict.fromkeys(OP_KINDS, 0)
    for i in range(f.n_instructions()):
        op = f.instruction_id(i)
        if op in _IGNORED:
            continue
        ops[_CODE.get(op, "other")] += 1
    c_lines = _body_lines(_compile.c_source(f))
    t_ns = float("nan")
    if measure and _compile.compiler() is not None:
        ins = f.mx_in()
        loop = ca.Function("qc_law_bench", ins, list(f.map(repeat, "serial")(*ins)))
        cf = _compile.compile_function(loop)
        if cf is not None:
            args = [np.zeros(a.shape) for a in f.mx_in()]
            args[0][channel("altitude").index] = 3.0  # hover height, away from the ground
            cf(*args)
            best = np.inf
            for _ in range(5):
                t0 = time.perf_counter()
                cf(*args)
                best = min(best, time.perf_counter() - t0)
            t_ns = best / repeat * 1e9
    return EmbeddedCost(controller=type(controller).__name__, flops=sum(ops.values()), ops=ops,
                        inputs=sum(a.numel() for a in f.mx_in()), work=int(f.sz_w()),
                        c_lines=c_lines, time_ns=t_ns)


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
    rows = []
    for label, (ctrl, model) in laws.items():
        r = embedded_cost(ctrl, model, **kwargs).row()
        r[0] = label
        rows.append(r)
    header = ["law", "flops", *OP_KINDS, "inputs", "work", "C lines", "time per evaluation"]
    units = [""] * (len(header) - 3) + ["doubles", "", "ns"]
    return Table(header, rows, units=units, title="Embedded cost of each law",
                 caption="Gains and parameters built in as constants; operations of the "
                         "generated code after common-subexpression elimination; time of the "
                         "compiled code on this machine (n/a without a C compiler).", fmt=".4g")
