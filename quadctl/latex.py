"""LaTeX for scalar CasADi SX expressions (no dependency beyond CasADi).

:func:`to_latex` walks the expression graph (``op()``, ``dep()``) and prints
it with the usual operator precedences, fractions for divisions and readable
names for quadctl's symbols (``dphi`` -> ``\\dot{\\phi}``, ``ddz_d`` ->
``\\ddot{z}_d``, ``Ixx`` -> ``I_{xx}``, ``roll_c`` -> ``c_{\\phi}``).

A CasADi expression is a graph whose nodes can be used many times (the
derived laws reuse ``cos(phi) cos(theta)``, the rotor-speed estimate, ...).
Printed as a tree, every use repeats the whole subexpression, and the
backstepping roll law runs to tens of thousands of characters.  By
default :func:`to_latex` prints each shared subexpression once, as a named
intermediate ``w_{1}, w_{2}, ...`` in a "where" list after the expression
(:func:`shared_subexpressions` gives the same split as CasADi expressions);
``shared=False`` prints the tree.  The laws of :class:`~quadctl.SlidingMode`
and :class:`~quadctl.Backstepping` expose it as ``latex(channel)``.
"""

from __future__ import annotations

import re

import casadi as ca

from ._validate import is_int
from . import channels as _channels

__all__ = ["to_latex", "symbol_latex", "shared_subexpressions", "MIN_SHARED_LENGTH"]

_SYMBOL = {c.state: c.symbol for c in _channels.CHANNELS}
"""State name -> LaTeX symbol (``phi`` -> ``\\phi``), from the channel table."""
_GREEK = {**_SYMBOL, "Omega": r"\Omega", "omega": r"\omega"}
_CHANNEL_NAMES = "|".join(c.name for c in _channels.CHANNELS)
_STATE_NAMES = "|".join(_SYMBOL)
_PARAMS = {"Ixx": "I_{xx}", "Iyy": "I_{yy}", "Izz": "I_{zz}", "Jr": "J_r", "Kf": "K_f",
           "Km": "K_M", "l": "l", "m": "m", "g": "g", "Omega_r": r"\Omega_r",
           "omega_min": r"\Omega_{\min}", "omega_max": r"\Omega_{\max}"}

# precedence: larger binds tighter
_ADD, _MUL, _UNARY, _ATOM = 1, 2, 3, 4

MIN_SHARED_LENGTH = 24
"""A subexpression used more than once is named when its LaTeX (its own
shared parts already named) has at least this many characters."""

_SHARED_NAME = "w"
"""Base name of the intermediates: ``w1`` -> ``w_{1}``."""


def symbol_latex(name: str) -> str:
    """LaTeX for one of quadctl's symbol names.

    Parameters
    ----------
    name : str
        E.g. ``"dphi"``, ``"ddz_d"``, ``"Ixx"``, ``"pitch_k1"``, ``"kr_x"``.

    Returns
    -------
    str

    Examples
    --------
    >>> symbol_latex("ddphi_d"), symbol_latex("Ixx"), symbol_latex("yaw_k2")
    ('\\\\ddot{\\\\phi}_d', 'I_{xx}', 'k_{2,\\\\psi}')
    >>> symbol_latex("a1_phi"), symbol_latex("a5_3")
    ('a_{1,\\\\phi}', 'a_{5,3}')
    """
    if name in _PARAMS:
        return _PARAMS[name]
    m = re.fullmatch(rf"({_CHANNEL_NAMES})_(c|k1|k2|kp|ki|kd)", name)
    if m:
        ch, g = _channels.channel(m.group(1)).symbol, m.group(2)
        base, sub = (g[0], g[1:]) if len(g) > 1 else (g, "")
        return f"{base}_{{{sub + ',' if sub else ''}{ch}}}"
    m = re.fullmatch(rf"(d{{0,3}})({_STATE_NAMES})(_d)?", name)
    if m:
        core = _GREEK.get(m.group(2), m.group(2))
        dots = {"": "", "d": r"\dot", "dd": r"\ddot", "ddd": r"\dddot"}[m.group(1)]
        s = f"{dots}{{{core}}}" if dots else core
        return s + ("_d" if m.group(3) else "")
    m = re.fullmatch(rf"a(\d)_({_STATE_NAMES}|\d)", name)
    if m:
        return f"a_{{{m.group(1)},{_GREEK.get(m.group(2), m.group(2))}}}"
    m = re.fullmatch(r"(k[rt])_([xyz])", name)
    if m:
        return f"k_{{{m.group(1)[1]},{m.group(2)}}}"
    m = re.fullmatch(r"([A-Za-z]+)(\d+)", name)
    if m:
        return f"{_GREEK.get(m.group(1), m.group(1))}_{{{m.group(2)}}}"
    return r"\mathrm{" + name.replace("_", r"\_") + "}"


def _num(v: float) -> str:
    """A non-negative constant: ``2``, ``0.25``, ``1.5 \\times 10^{-5}``."""
    if v == int(v) and abs(v) < 1e6:
        return str(int(v))
    text = f"{v:.6g}"
    if "e" not in text:
        return text
    mantissa, exponent = text.split("e")
    return rf"{mantissa} \times 10^{{{int(exponent)}}}"


def _paren(s, prec, need):
    return rf"\left({s}\right)" if prec < need else s


def _leaf(e):
    """(latex, precedence) of a symbol or constant, else ``None``."""
    if e.is_symbolic():
        return symbol_latex(e.name()), _ATOM
    if e.is_constant():
        v = float(e)
        s = _num(abs(v))
        return ("-" + s, _UNARY) if v < 0 else (s, _ATOM)
    return None


def _walk(e):
    """(latex, precedence) of a scalar SX element, printed as a tree."""
    leaf = _leaf(e)
    if leaf is not None:
        return leaf
    return _format(e, [_walk(e.dep(i)) for i in range(e.n_dep())])


def _format(e, args):
    """(latex, precedence) of the operation of ``e`` on its printed arguments."""
    op = e.op()
    if op == ca.OP_ADD:
        (a, _), (b, pb) = args
        if b.startswith("-"):
            return f"{a} - {b[1:]}" if pb >= _MUL or pb == _UNARY else f"{a} + {b}", _ADD
        return f"{a} + {b}", _ADD
    if op == ca.OP_SUB:
        (a, _), (b, pb) = args
        return f"{a} - {_paren(b, pb, _MUL)}", _ADD
    if op == ca.OP_MUL:
        (a, pa), (b, pb) = args
        return f"{_paren(a, pa, _MUL)} \\, {_paren(b, pb, _MUL)}", _MUL
    if op == ca.OP_DIV:
        (a, _), (b, _) = args
        return rf"\frac{{{a}}}{{{b}}}", _ATOM
    if op == ca.OP_TWICE:
        (a, pa), = args
        return f"2 \\, {_paren(a, pa, _MUL)}", _MUL
    if op == ca.OP_NEG:
        (a, pa), = args
        return "-" + _paren(a, pa, _MUL), _UNARY
    if op == ca.OP_INV:
        (a, _), = args
        return rf"\frac{{1}}{{{a}}}", _ATOM
    if op == ca.OP_SQ:
        (a, pa), = args
        return f"{_paren(a, pa, _ATOM)}^{{2}}", _ATOM
    if op in (ca.OP_POW, ca.OP_CONSTPOW):
        (a, pa), (b, _) = args
        return f"{_paren(a, pa, _ATOM)}^{{{b}}}", _ATOM
    if op == ca.OP_SQRT:
        return rf"\sqrt{{{args[0][0]}}}", _ATOM
    if op == ca.OP_FABS:
        return rf"\left|{args[0][0]}\right|", _ATOM
    funcs = {ca.OP_SIN: r"\sin", ca.OP_COS: r"\cos", ca.OP_TAN: r"\tan", ca.OP_EXP: r"\exp",
             ca.OP_LOG: r"\log", ca.OP_TANH: r"\tanh", ca.OP_SIGN: r"\operatorname{sign}",
             ca.OP_ATAN: r"\arctan"}
    if op in funcs:
        return rf"{funcs[op]}\left({args[0][0]}\right)", _ATOM
    if op in (ca.OP_FMAX, ca.OP_FMIN):
        name = r"\max" if op == ca.OP_FMAX else r"\min"
        return rf"{name}\left({args[0][0]}, {args[1][0]}\right)", _ATOM
    if op == ca.OP_IF_ELSE_ZERO:
        (c, _), (a, _) = args
        return rf"\left[{c}\right] {a}", _MUL
    rel = {ca.OP_LT: "<", ca.OP_LE: r"\le", ca.OP_EQ: "=", ca.OP_NE: r"\ne",
           ca.OP_AND: r"\land", ca.OP_OR: r"\lor"}
    if op in rel:
        (a, _), (b, _) = args
        return f"{a} {rel[op]} {b}", _ADD
    if op == ca.OP_NOT:  # \neg (\lnot is not in matplotlib's mathtext); a relation in ()
        (a, pa), = args
        return rf"\neg {_paren(a, pa, _ATOM)}", _UNARY
    raise ValueError(f"to_latex: no LaTeX for the CasADi operation {op} in {e}")


def _nodes(e):
    """The distinct nodes below scalar ``e`` (post-order: arguments first) and
    how many times each is used as an argument, keyed by ``element_hash``."""
    order, uses, seen = [], {}, set()
    stack = [(e, False)]
    while stack:
        node, expanded = stack.pop()
        h = node.element_hash()
        if expanded:
            order.append(node)
            continue
        if h in seen:
            continue
        seen.add(h)
        stack.append((node, True))
        if _leaf(node) is None:
            for i in range(node.n_dep()):
                d = node.dep(i)
                uses[d.element_hash()] = uses.get(d.element_hash(), 0) + 1
                stack.append((d, False))
    return order, uses


def _split(e, min_length):
    """Walk the graph of scalar ``e`` once: ``(latex of e, [(k, latex of w_k)], body,
    [(w_k symbol, definition)])`` with the shared subexpressions named."""
    e = ca.cse(ca.SX(e))[0]   # equal subexpressions (same operations on the same nodes) merged
    order, uses = _nodes(e)
    text, expr = {}, {}
    defs_tex, defs_sx = [], []
    for node in order:
        h = node.element_hash()
        leaf = _leaf(node)
        if leaf is not None:
            text[h], expr[h] = leaf, node
            continue
        deps = [node.dep(i) for i in range(node.n_dep())]
        t = _format(node, [text[d.element_hash()] for d in deps])
        args = [expr[d.element_hash()] for d in deps]
        x = ca.SX.unary(node.op(), args[0]) if len(args) == 1 else ca.SX.binary(
            node.op(), args[0], args[1])
        if uses.get(h, 0) >= 2 and len(t[0]) >= min_length:
            k = len(defs_tex) + 1
            w = ca.SX.sym(f"{_SHARED_NAME}{k}")
            defs_tex.append((k, t[0]))
            defs_sx.append((w, x))
            t, x = (symbol_latex(w.name()), _ATOM), w
        text[h], expr[h] = t, x
    root = e.element_hash()
    return text[root][0], defs_tex, expr[root], defs_sx


def shared_subexpressions(expr, *, min_length: int = MIN_SHARED_LENGTH):
    """Split a scalar expression into named intermediates, each shared part once.

    A subexpression used more than once whose LaTeX (its own shared parts
    already named) has at least ``min_length`` characters becomes a symbol
    ``w1, w2, ...``; the intermediates are numbered so that each is defined
    in terms of earlier ones.  Substituting them back, last first, gives
    ``expr`` again.  :func:`to_latex` prints this split.

    Parameters
    ----------
    expr : casadi.SX
        A scalar (1 x 1) expression.
    min_length : int
        Shortest LaTeX worth a name [characters].

    Returns
    -------
    body : casadi.SX
        ``expr`` in terms of its symbols and the intermediates.
    definitions : list of (casadi.SX, casadi.SX)
        ``(w_k, its definition)`` in order.

    Raises
    ------
    TypeError, ValueError
        As :func:`to_latex`.

    Examples
    --------
    >>> import casadi as ca
    >>> phi, theta = ca.SX.sym("phi"), ca.SX.sym("theta")
    >>> c = ca.cos(phi) * ca.cos(theta)
    >>> body, defs = shared_subexpressions(ca.sin(c) / c, min_length=10)
    >>> body, [(str(w), str(d)) for w, d in defs]
    (SX((sin(w1)/w1)), [('w1', '(cos(phi)*cos(theta))')])
    """
    e = _scalar(expr)
    _, _, body, defs = _split(e, _min_length(min_length))
    return body, defs


def _scalar(expr):
    if not isinstance(expr, ca.SX):
        raise TypeError(f"expr must be a casadi.SX, got {type(expr).__name__}")
    if expr.numel() != 1:
        raise ValueError(f"expr must be scalar, got shape {expr.shape}")
    return expr[0]


def _min_length(v):
    if not is_int(v) or v < 1:
        raise ValueError(f"min_length must be a positive int, got {v!r}")
    return int(v)


def to_latex(expr, lhs=None, *, shared: bool = True,
             min_length: int = MIN_SHARED_LENGTH) -> str:
    """LaTeX of a scalar CasADi SX expression, optionally as an equation.

    Parameters
    ----------
    expr : casadi.SX
        A scalar (1 x 1) expression.
    lhs : str or casadi.SX, optional
        Left-hand side: the result is ``"<lhs> = <expr>"``.  A string is
        LaTeX, used as it is (``"U_2"``, ``r"\\dot{\\phi}"``); a scalar
        symbolic SX is named like the symbols of `expr` (``U2`` -> ``U_{2}``,
        ``dphi`` -> ``\\dot{\\phi}``).
    shared : bool
        Print each shared subexpression once, as an intermediate ``w_{k}``
        defined in a "where" list after the expression (see
        :func:`shared_subexpressions`); ``False``: print the tree, every
        use in full.
    min_length : int
        With ``shared``: shortest LaTeX worth a name [characters].

    Returns
    -------
    str
        LaTeX math (no surrounding ``$``), one line:
        ``<lhs> = <expr> \\quad \\mathrm{where} \\quad w_{1} = ..., \\quad
        w_{2} = ...`` when intermediates are named.

    Raises
    ------
    TypeError
        `expr` is not a ``casadi.SX``; `lhs` is neither a string nor a
        symbolic SX.
    ValueError
        `expr` is not scalar; `lhs` is an empty string or an SX that is not
        one symbol.

    Examples
    --------
    >>> import casadi as ca
    >>> phi, Ixx = ca.SX.sym("phi"), ca.SX.sym("Ixx")
    >>> to_latex((2 * phi + ca.sin(phi)) / Ixx)
    '\\\\frac{2 \\\\, \\\\phi + \\\\sin\\\\left(\\\\phi\\\\right)}{I_{xx}}'
    >>> print(to_latex(-3 * phi, lhs="U_2"))
    U_2 = -3 \\, \\phi
    >>> print(to_latex(phi / Ixx, lhs=ca.SX.sym("ddphi")))
    \\ddot{\\phi} = \\frac{\\phi}{I_{xx}}
    >>> dphi = ca.SX.sym("dphi")
    >>> e = ca.sqrt(Ixx + phi**2)
    >>> print(to_latex(phi / e + dphi * e, lhs="u", min_length=10))
    u = \\frac{\\phi}{w_{1}} + \\dot{\\phi} \\, w_{1} \\quad \\mathrm{where} \\quad w_{1} = \\sqrt{I_{xx} + \\phi^{2}}
    """
    e = _scalar(expr)
    if shared:
        rhs, defs, _, _ = _split(e, _min_length(min_length))
        if defs:
            rhs += r" \quad \mathrm{where} \quad " + r", \quad ".join(
                f"{symbol_latex(f'{_SHARED_NAME}{k}')} = {t}" for k, t in defs)
    else:
        rhs = _walk(e)[0]
    if lhs is None:
        return rhs
    return f"{_lhs(lhs)} = {rhs}"


def _lhs(lhs) -> str:
    if isinstance(lhs, str):
        if not lhs.strip():
            raise ValueError("lhs must be non-empty LaTeX such as 'U_2', got an empty string")
        return lhs
    if isinstance(lhs, ca.SX):
        if lhs.numel() != 1 or not lhs[0].is_symbolic():
            raise ValueError(f"lhs as a casadi.SX must be one symbol, got {lhs}")
        return symbol_latex(lhs[0].name())
    raise TypeError(f"lhs must be a LaTeX string or a casadi.SX symbol, got "
                    f"{type(lhs).__name__} {lhs!r}")
