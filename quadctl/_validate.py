"""Argument checks shared across quadctl (private)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["named_vector"]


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
                v[names.index(k)] = float(val)
            except (TypeError, ValueError):
                raise ValueError(f"{argname}[{k!r}] must be a real number, got {val!r}") from None
    else:
        try:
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
        raise ValueError(f"{argname} must be finite; {argname}[{i}] ({names[i]}) is {v[i]!r}")
    return v
