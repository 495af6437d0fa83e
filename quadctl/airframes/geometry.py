"""Rotor geometry of a quadrotor: where the rotors are, which way they spin,
and the mixer that follows.

The body frame is quadctl's z-up body frame (x forward, y left, z up, see
``docs/conventions.rst``).  A rotor ``j`` at ``(x_j, y_j)`` in the rotor
plane, spinning with direction ``s_j`` (+1 counter-clockwise seen from
above, i.e. about +z; -1 clockwise) with thrust ``F_j = Kf c_j Omega_j^2``
and drag moment ``Q_j = Km m_j Omega_j^2`` gives the body moments

    tau_x = sum_j y_j F_j,    tau_y = -sum_j x_j F_j,    tau_z = -sum_j s_j Q_j

(a rotor spinning about +z is pushed about -z by the air).  quadctl's inputs
keep eq 3.26's convention: ``U1`` the total thrust, ``U2 = tau_x / l`` and
``U3 = tau_y / l`` (forces, the moments divided by the arm length ``l``),
``U4 = tau_z``; so with the positions written in units of ``l``,

    U = diag(Kf, Kf, Kf, Km) G Omega^2,
    G = [[c_j], [c_j y_j / l], [-c_j x_j / l], [-s_j m_j]],

and the inverse mixer is ``G^-1 diag(1/Kf, 1/Kf, 1/Kf, 1/Km)`` with
``G^-1`` the exact inverse of ``G``, correctly rounded (computed in rational
arithmetic, so the thesis's "+" frame gets eq 3.27's 1/4 and 1/2 exactly).
The gyroscopic term of eq 3.5 uses ``Omega_r = sum_j s_j Omega_j``.

The thesis's "+" frame (eqs 3.26-3.29; eq 3.26 as printed is singular, see
the errata) is :meth:`RotorLayout.plus`: rotor 1 at ``-x``, 2 at ``-y``, 3
at ``+x``, 4 at ``+y``, rotors 1 and 3 clockwise.  :meth:`RotorLayout.cross`
is the "x" frame of the Crazyflie and of RotorPy's airframes: rotor 1
front-left, 2 front-right, 3 back-right, 4 back-left, rotors 1 and 3
clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

__all__ = ["RotorLayout"]

_H = math.sqrt(0.5)


def _tuple4(value, name, *, kind=float):
    try:
        vals = tuple(value)
    except TypeError:
        raise TypeError(f"RotorLayout.{name} must be a sequence of 4 entries, got {value!r}") \
            from None
    if len(vals) != 4:
        raise ValueError(f"RotorLayout.{name} must have 4 entries (one per rotor), got "
                         f"{len(vals)}: {value!r}")
    return vals


def _exact_inverse(G: np.ndarray) -> np.ndarray:
    """The inverse of a float matrix, exact in rational arithmetic and then
    correctly rounded to floats (floats are rationals, so this is the true
    inverse of the given matrix)."""
    n = G.shape[0]
    A = [[Fraction(float(G[i, j])) for j in range(n)] + [Fraction(int(i == j)) for j in range(n)]
         for i in range(n)]
    for c in range(n):
        piv = max(range(c, n), key=lambda r: abs(A[r][c]))
        if A[piv][c] == 0:
            raise ValueError("the rotor layout's mixer is singular: the rotors cannot produce "
                             "an independent thrust, roll, pitch and yaw moment")
        A[c], A[piv] = A[piv], A[c]
        p = A[c][c]
        A[c] = [v / p for v in A[c]]
        for r in range(n):
            if r != c and A[r][c] != 0:
                f = A[r][c]
                A[r] = [a - f * b for a, b in zip(A[r], A[c])]
    return np.array([[float(v) for v in row[n:]] for row in A])


@dataclass(frozen=True)
class RotorLayout:
    """Where the four rotors sit and which way they spin (the structure of an airframe).

    Parameters
    ----------
    positions : sequence of 4 (x, y) pairs
        Rotor hub positions in the body frame (x forward, y left), in units of
        the arm length ``l`` (``QuadrotorParams.arm_length``), so that the
        airframe scales with ``l``.
    spins : sequence of 4 of {+1, -1}
        Spin direction of each rotor: +1 counter-clockwise seen from above
        (angular velocity along body +z), -1 clockwise.
    thrust_factors, moment_factors : sequence of 4 positive floats
        Per-rotor thrust and drag-moment coefficients relative to
        ``Kf`` and ``Km`` (rotor ``j`` gives ``Kf c_j Omega_j^2`` and
        ``Km m_j Omega_j^2``).  Default all 1.
    name : str
        A label for reprs and tables.

    Examples
    --------
    >>> lay = RotorLayout.plus()
    >>> lay.matrix().tolist()[3]           # eq 3.29: U4 = Km (O1^2 - O2^2 + O3^2 - O4^2)
    [1.0, -1.0, 1.0, -1.0]
    >>> lay.inverse()[0].tolist()          # eq 3.27, rotor 1: 1/(4Kf), 0, 1/(2Kf), 1/(4Km)
    [0.25, 0.0, 0.5, 0.25]
    >>> RotorLayout.cross().name
    'x'
    """

    positions: tuple = field(default_factory=lambda: ((-1.0, 0.0), (0.0, -1.0), (1.0, 0.0),
                                                       (0.0, 1.0)))
    spins: tuple = (-1, 1, -1, 1)
    thrust_factors: tuple = (1.0, 1.0, 1.0, 1.0)
    moment_factors: tuple = (1.0, 1.0, 1.0, 1.0)
    name: str = "+"

    def __post_init__(self):
        pos = _tuple4(self.positions, "positions")
        clean = []
        for j, pj in enumerate(pos):
            try:
                xy = tuple(float(v) for v in pj)
            except (TypeError, ValueError):
                raise TypeError(f"RotorLayout.positions[{j}] must be an (x, y) pair of numbers, "
                                f"got {pj!r}") from None
            if len(xy) != 2 or not all(math.isfinite(v) for v in xy):
                raise ValueError(f"RotorLayout.positions[{j}] must be a finite (x, y) pair, "
                                 f"got {pj!r}")
            clean.append(xy)
        object.__setattr__(self, "positions", tuple(clean))
        spins = _tuple4(self.spins, "spins")
        for j, s in enumerate(spins):
            if isinstance(s, bool) or s not in (1, -1):
                raise ValueError(f"RotorLayout.spins[{j}] must be +1 (counter-clockwise) or -1 "
                                 f"(clockwise), got {s!r}")
        object.__setattr__(self, "spins", tuple(int(s) for s in spins))
        for name in ("thrust_factors", "moment_factors"):
            vals = _tuple4(getattr(self, name), name)
            out = []
            for j, v in enumerate(vals):
                if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                    raise TypeError(f"RotorLayout.{name}[{j}] must be a number, got {v!r}")
                if not (math.isfinite(float(v)) and float(v) > 0):
                    raise ValueError(f"RotorLayout.{name}[{j}] must be positive and finite, "
                                     f"got {v!r}")
                out.append(float(v))
            object.__setattr__(self, name, tuple(out))
        if not isinstance(self.name, str):
            raise TypeError(f"RotorLayout.name must be a str, got {self.name!r}")
        self.inverse()  # a singular layout is refused here

    # -- the standard frames ----------------------------------------------
    @classmethod
    def plus(cls) -> "RotorLayout":
        """The thesis's "+" frame (eqs 3.26-3.29): rotors on the body axes.

        Examples
        --------
        >>> RotorLayout.plus().positions[0]
        (-1.0, 0.0)
        """
        return cls()

    @classmethod
    def cross(cls) -> "RotorLayout":
        """The "x" frame: rotors at 45 degrees between the body axes (the
        numbering of the Crazyflie and of RotorPy's airframes: 1 front-left,
        2 front-right, 3 back-right, 4 back-left; 1 and 3 clockwise).

        Examples
        --------
        >>> [round(v, 4) for v in RotorLayout.cross().positions[0]]
        [0.7071, 0.7071]
        """
        return cls(positions=((_H, _H), (_H, -_H), (-_H, -_H), (-_H, _H)),
                   spins=(-1, 1, -1, 1), name="x")

    @classmethod
    def of(cls, value) -> "RotorLayout":
        """A layout from ``"+"``/``"plus"``, ``"x"``/``"cross"`` or a layout.

        Parameters
        ----------
        value : str or RotorLayout

        Returns
        -------
        RotorLayout

        Examples
        --------
        >>> RotorLayout.of("x") == RotorLayout.cross()
        True
        """
        if isinstance(value, RotorLayout):
            return value
        if value in ("+", "plus"):
            return cls.plus()
        if value in ("x", "cross"):
            return cls.cross()
        raise ValueError(f"layout must be '+', 'x' or a RotorLayout, got {value!r}")

    def replace(self, **changes) -> "RotorLayout":
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Field names and their new values.

        Returns
        -------
        RotorLayout

        Examples
        --------
        >>> RotorLayout.plus().replace(thrust_factors=(1.02, 1, 1, 1)).thrust_factors[0]
        1.02
        """
        import dataclasses

        return dataclasses.replace(self, **changes)

    # -- what the model reads ---------------------------------------------
    @property
    def is_symmetric(self) -> bool:
        """Whether every rotor takes an equal share of the collective thrust
        (the first column of :meth:`inverse` is 1/4 everywhere)."""
        return bool(np.all(self.inverse()[:, 0] == 0.25))

    def matrix(self) -> np.ndarray:
        """``G`` of the module docstring: ``U = diag(Kf, Kf, Kf, Km) G Omega^2``.

        Returns
        -------
        numpy.ndarray
            Shape (4, 4); rows thrust, roll (per ``l``), pitch (per ``l``), yaw.
        """
        c, m, s = self.thrust_factors, self.moment_factors, self.spins
        x = [p[0] for p in self.positions]
        y = [p[1] for p in self.positions]
        return np.array([[c[j] for j in range(4)],
                         [c[j] * y[j] for j in range(4)],
                         [-c[j] * x[j] for j in range(4)],
                         [-s[j] * m[j] for j in range(4)]], dtype=float) + 0.0

    def inverse(self) -> np.ndarray:
        """``G^-1``, exact and then correctly rounded (see the module docstring).

        Returns
        -------
        numpy.ndarray
            Shape (4, 4): ``Omega^2 = G^-1 diag(1/Kf, 1/Kf, 1/Kf, 1/Km) U``.
        """
        cached = self.__dict__.get("_inverse")
        if cached is None:
            cached = _exact_inverse(self.matrix())
            object.__setattr__(self, "_inverse", cached)
        return cached.copy()

    def key(self) -> tuple:
        """A hashable key of what changes the model's expressions."""
        return ("RotorLayout", self.positions, self.spins, self.thrust_factors,
                self.moment_factors)

    def __repr__(self):
        if self == RotorLayout.plus().replace(name=self.name) and self.name == "+":
            return "RotorLayout.plus()"
        if self == RotorLayout.cross():
            return "RotorLayout.cross()"
        return (f"RotorLayout(positions={self.positions}, spins={self.spins}, "
                f"thrust_factors={self.thrust_factors}, moment_factors={self.moment_factors}, "
                f"name={self.name!r})")

    def __eq__(self, other):
        if not isinstance(other, RotorLayout):
            return NotImplemented
        return self.key() == other.key() and self.name == other.name

    def __hash__(self):
        return hash((self.key(), self.name))
