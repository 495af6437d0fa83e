"""Argument checks shared across quadctl (private).

One rule everywhere: an argument is checked where it enters the library,
before any work; a wrong kind is a ``TypeError``, a wrong value a
``ValueError``, and the message names the argument and the value.  Numbers are
Python ``int``/``float`` or numpy scalars (``np.int64``, ``np.float32``, 0-d
arrays); ``bool`` and strings are not numbers.  NaN and ``inf`` are rejected
unless a check allows them.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Hashable, Mapping

import numpy as np

__all__ = ["named_vector", "real", "positive", "nonnegative", "count", "choice",
           "mapping_keys", "finite_or_inf"]


def named_vector(value, default, names, argname: str) -> np.ndarray:
    """A vector from ``None`` (``default``), a mapping name -> value
    (overriding ``default``) or an array_like with one entry per name.

    Raises ``ValueError`` naming ``argname`` for a wrong length, an unknown
    name or a non-finite entry.

    Examples
    --------
    >>> named_vector({"b": 2}, [0.0, 0.0], ("a", "b"), "v").tolist()
    [0.0, 2.0]
    """
    n = len(names)
    names = list(names)
    if value is None:
        v = np.array(default, dtype=float)
    elif isinstance(value, Mapping):
        v = np.array(default, dtype=float)
        for k, val in value.items():
            if k not in names:
                raise ValueError(f"{argname}: unknown name {k!r}; expected names from {names}")
            try:
                v[names.index(k)] = real(val, f"{argname}[{k!r}]", allow_inf=True,
                                         allow_nan=True)  # non-finite: named below
            except (TypeError, ValueError):
                raise ValueError(f"{argname}[{k!r}] must be a real number, got {val!r}") from None
    else:
        try:
            raw = np.asarray(value)
            if raw.dtype.kind not in "iuf" and raw.dtype != object:
                raise TypeError  # bool, str, complex: not real numbers
            v = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{argname} must be an array of {n} real numbers, "
                             f"got {value!r}") from None
        if v.ndim > 1 and v.size == n:
            v = v.ravel()
        if v.ndim != 1 or v.size != n:
            raise ValueError(f"{argname} must have {n} entries ({', '.join(names)}), "
                             f"got shape {np.shape(value)}")
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{argname} must be finite; {argname}[{i}] ({names[i]}) is {float(v[i])!r}")
    return v


def _describe(value) -> str:
    return f"{type(value).__name__} {value!r}"


def is_real(value) -> bool:
    """Whether ``value`` is a real scalar: a Python or numpy integer or float (or a
    0-d real array), not a bool.

    Examples
    --------
    >>> import numpy as np
    >>> is_real(np.float32(1.5)), is_real(np.int64(2)), is_real(True), is_real("1")
    (True, True, False, False)
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_int(value) -> bool:
    """Whether ``value`` is an integer scalar: Python or numpy, not a bool.

    Examples
    --------
    >>> import numpy as np
    >>> is_int(np.int64(3)), is_int(3.0), is_int(False)
    (True, False, False)
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def real(value, name: str, *, minimum=None, maximum=None, strict: bool = False,
         allow_inf: bool = False, allow_nan: bool = False) -> float:
    """A real scalar as a Python float.

    Python ``int``/``float`` and numpy integer and floating scalars
    (``np.int64``, ``np.float32``, ...) and 0-d real arrays are accepted;
    ``bool``, strings, complex numbers and sequences are not.

    Parameters
    ----------
    value
        The argument.
    name : str
        Its name in messages (``"Sine.frequency"``).
    minimum, maximum : float, optional
        Bounds, inclusive (``strict=True``: exclusive).
    strict : bool
        Whether the bounds are exclusive.
    allow_inf, allow_nan : bool
        Whether ``+-inf`` / NaN pass (default: both rejected).

    Returns
    -------
    float

    Raises
    ------
    TypeError
        Not a real scalar (the message names ``name`` and the value).
    ValueError
        Non-finite where not allowed, or out of bounds.

    Examples
    --------
    >>> import numpy as np
    >>> real(np.float32(0.5), "x"), real(np.int64(3), "n", minimum=0)
    (0.5, 3.0)
    >>> real(float("inf"), "x")
    Traceback (most recent call last):
    ...
    ValueError: x must be finite, got inf
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {_describe(value)}")
    v = float(value)
    if math.isnan(v):
        if not allow_nan:
            raise ValueError(f"{name} must not be NaN")
        return v
    if math.isinf(v) and not allow_inf:
        raise ValueError(f"{name} must be finite, got {v!r}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {minimum:g}, got {v!r}")
    if maximum is not None and (v > maximum or (strict and v == maximum)):
        raise ValueError(f"{name} must be {'<' if strict else '<='} {maximum:g}, got {v!r}")
    return v


def positive(value, name: str, **kw) -> float:
    """A real scalar ``> 0`` (see :func:`real` for the other options).

    Examples
    --------
    >>> positive(2, "dt")
    2.0
    >>> positive(0.0, "dt")
    Traceback (most recent call last):
    ...
    ValueError: dt must be > 0, got 0.0
    """
    return real(value, name, minimum=0.0, strict=True, **kw)


def nonnegative(value, name: str, **kw) -> float:
    """A real scalar ``>= 0`` (see :func:`real` for the other options).

    Examples
    --------
    >>> nonnegative(0, "effort")
    0.0
    """
    return real(value, name, minimum=0.0, **kw)


def count(value, name: str, *, minimum: int = 0) -> int:
    """An integer ``>= minimum`` (Python or numpy integer; not bool, not float).

    Examples
    --------
    >>> import numpy as np
    >>> count(np.int64(30), "popsize", minimum=2)
    30
    >>> count(1, "popsize", minimum=2)
    Traceback (most recent call last):
    ...
    ValueError: popsize must be an integer >= 2, got 1
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {_describe(value)}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {int(value)}")
    return int(value)


def choice(value, name: str, choices):
    """``value`` if it is one of ``choices``; else ``ValueError`` listing them.

    Examples
    --------
    >>> choice("wide", "layout", ("wide", "long"))
    'wide'
    >>> choice("tall", "layout", ("wide", "long"))
    Traceback (most recent call last):
    ...
    ValueError: layout must be one of ['wide', 'long'], got 'tall'
    """
    choices = list(choices)
    try:
        ok = value in choices
    except TypeError:  # unhashable/uncomparable
        ok = False
    if not ok:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value


def mapping_keys(value, name: str, valid, *, resolve=None) -> dict:
    """Check the keys of a mapping against the names allowed for it.

    Parameters
    ----------
    value : Mapping
        The argument (``{"roll": 0.1}``).
    name : str
        Its name in messages (``"yfinal"``).
    valid : sequence of str
        The names accepted, listed in the message for a wrong key.
    resolve : callable, optional
        ``resolve(key)`` -> canonical key, raising ``ValueError``/``KeyError``/
        ``TypeError`` for an unknown one (e.g. a channel lookup).  Default:
        the key must be in ``valid`` itself.

    Returns
    -------
    dict
        Canonical key -> value, in the mapping's order.

    Raises
    ------
    TypeError
        ``value`` is not a mapping.
    ValueError
        A key is unknown (the message names it and the valid names), or two
        keys name the same thing.

    Examples
    --------
    >>> mapping_keys({"b": 1}, "w", ["a", "b"])
    {'b': 1}
    >>> mapping_keys({"rol": 0.1}, "yfinal", ["roll", "pitch"])
    Traceback (most recent call last):
    ...
    ValueError: yfinal: unknown key 'rol'; valid keys are ['roll', 'pitch']
    """
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a mapping, got {_describe(value)}")
    valid = list(valid)
    out: dict = {}
    seen: dict = {}
    for k, v in value.items():
        if resolve is None:
            ok = isinstance(k, Hashable) and k in valid
            key = k
        else:
            try:
                key, ok = resolve(k), True
            except (KeyError, TypeError, ValueError):
                ok = False
        if not ok:
            raise ValueError(f"{name}: unknown key {k!r}; valid keys are {valid}")
        if key in out:
            raise ValueError(f"{name}: keys {seen[key]!r} and {k!r} name the same entry")
        out[key], seen[key] = v, k
    return out


def finite_or_inf(values) -> np.ndarray:
    """Costs as floats with every non-finite entry (NaN, +-inf) replaced by ``+inf``.

    The one rule for a cost that came back non-finite: the candidate is
    treated as diverged (worst possible), never handed on as NaN.

    Examples
    --------
    >>> finite_or_inf([1.0, float("nan"), -float("inf")]).tolist()
    [1.0, inf, inf]
    """
    a = np.array(values, dtype=float)
    a[~np.isfinite(a)] = np.inf
    return a
