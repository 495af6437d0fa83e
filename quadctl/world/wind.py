"""Wind fields: constant wind, the 1-cosine discrete gust, Dryden turbulence.

A wind field gives the inertial wind velocity ``w(t)`` [m/s], components
``(x, y, z)`` in the z-up inertial frame (``x, y`` horizontal, ``z`` up).
Every field is a frozen dataclass usable in two ways that give the same
numbers:

* numerically, ``field(t)`` for a time ``t`` [s] or a 1-D array of times:
  a numpy array of shape ``(3,)`` or ``(len(t), 3)``;
* symbolically, ``field.expression(t, numbers)`` with ``t`` a
  ``casadi.SX`` scalar and ``numbers`` a ``casadi.SX`` column (or numpy
  array) of length :attr:`WindField.n_params` laid out as
  :meth:`WindField.values`: a ``casadi.SX`` of shape ``(3, 1)``, built from
  elementary operations only (``cos``, ``fmin``/``fmax``, arithmetic), so
  it can sit inside an SX closed loop.

As for :mod:`quadctl.scenarios`, the *numbers* (velocities, times, the
random frequencies, phases and amplitudes of a turbulence realisation) are
inputs of the expression and only the *structure*
(:meth:`WindField.structure_key`: the class, the number of cosine
components) changes its shape: a Monte-Carlo campaign changes the seed
without rebuilding anything.

Fields add up: ``ConstantWind(...) + GustWind(...) + DrydenWind(...)`` is a
:class:`SumWind`.

References
----------
U.S. Department of Defense, MIL-F-8785C (1980), "Flying Qualities of
Piloted Airplanes", section 3.7 (atmospheric disturbances).
U.S. Department of Defense, MIL-HDBK-1797 (1997), "Flying Qualities of
Piloted Aircraft".
M. Shinozuka and G. Deodatis, "Simulation of stochastic processes by
spectral representation", Applied Mechanics Reviews 44(4), 1991.

Examples
--------
>>> import casadi as ca
>>> w = ConstantWind((2.0, 0.0, 0.0)) + GustWind((0.0, 3.0, 0.0), start=1.0, rise=0.5)
>>> w(1.25).round(12).tolist()                # half-way up the gust
[2.0, 1.5, 0.0]
>>> t, q = ca.SX.sym("t"), ca.SX.sym("q", w.n_params)
>>> f = ca.Function("wind", [t, q], [w.expression(t, q)])
>>> f(1.25, w.values()).full().ravel().round(12).tolist()
[2.0, 1.5, 0.0]
"""

from __future__ import annotations

import math
import numbers as _numbers
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _validate as _v

__all__ = ["WindField", "ConstantWind", "GustWind", "DrydenWind", "SumWind",
           "low_altitude_turbulence", "FOOT", "LOW_ALTITUDE_CEILING", "MIN_REFERENCE_SPEED"]

FOOT = 0.3048
"""One international foot [m]."""

LOW_ALTITUDE_CEILING = 1000.0 * FOOT
"""Top of the MIL-F-8785C low-altitude turbulence model, 1000 ft [m]."""

MIN_REFERENCE_SPEED = 1.0
"""Smallest reference speed ``V`` of the frozen-turbulence hypothesis [m/s]
used when :class:`DrydenWind` takes ``V`` from the mean wind (``airspeed=None``)."""

_LOW_EDGE = 0.01
"""First bin edge of :class:`DrydenWind`'s frequency grid, in units of the
axis's corner frequency ``V/L`` (and at most 1 % of ``omega_max``)."""

_BISECTIONS = 60
"""Bisection steps inverting the v, w spectral distribution inside a bin (a bin
is narrower than its upper edge, so 60 halvings reach the last bit)."""

_AXES = "uvw"
"""The turbulence axes: longitudinal (along the mean horizontal wind), lateral, vertical."""


# ----------------------------------------------------------------------------
# argument checks
# ----------------------------------------------------------------------------
def _describe(value) -> str:
    return f"{type(value).__name__} {value!r}"


def _vector3(value, name: str, labels: str = "x, y, z") -> tuple[float, ...]:
    """Three finite real numbers as a tuple of floats (``bool`` is not a number)."""
    if isinstance(value, (str, bytes, Mapping)) or value is None:
        raise TypeError(f"{name} must be 3 real numbers ({labels}), got {_describe(value)}")
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise TypeError(f"{name} must be 3 real numbers ({labels}), got an array of "
                            f"dtype {value.dtype}: {value!r}")
        if value.size != 3 or sum(d != 1 for d in value.shape) != 1:
            raise ValueError(f"{name} must have 3 entries ({labels}), got shape {value.shape}")
        items = list(value.reshape(-1))
    else:
        try:
            items = list(value)
        except TypeError:
            raise TypeError(f"{name} must be 3 real numbers ({labels}), "
                            f"got {_describe(value)}") from None
        if len(items) != 3:
            raise ValueError(f"{name} must have 3 entries ({labels}), got {len(items)}: {value!r}")
    return tuple(_v.real(x, f"{name}[{i}]") for i, x in enumerate(items))


def _real_1d(value, name: str, unit: str) -> tuple[np.ndarray, bool]:
    """A real scalar or 1-D array as a 1-D float array, and whether it was a scalar
    (``TypeError``/``ValueError`` naming ``name`` otherwise, NaN and inf included)."""
    if isinstance(value, (ca.SX, ca.MX, ca.DM)):
        raise TypeError(f"{name} must be a float or a 1-D array [{unit}]; for a CasADi "
                        "symbol use field.expression(t, numbers)")
    raw = np.asarray(value)
    if raw.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real number or a 1-D array [{unit}], got "
                        f"{_describe(value)}")
    if raw.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape {raw.shape}")
    out = np.atleast_1d(raw.astype(float))
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out, raw.ndim == 0


def _times(t) -> tuple[np.ndarray, bool]:
    """Times as a 1-D float array, and whether ``t`` was a scalar."""
    return _real_1d(t, "t", "s")


def _seed(rng, name: str):
    """``rng`` as something ``numpy.random.default_rng`` takes; ``None`` -> fresh entropy."""
    if rng is None:
        return int(np.random.SeedSequence().entropy)
    if isinstance(rng, (bool, np.bool_)):
        raise TypeError(f"{name} must be None, an int seed or a numpy Generator, got {rng!r}")
    if isinstance(rng, np.ndarray) and rng.ndim == 0 and rng.dtype.kind in "iu":
        rng = rng[()]
    if isinstance(rng, _numbers.Integral):
        if rng < 0:
            raise ValueError(f"{name} must be a non-negative int seed, got {int(rng)}")
        return int(rng)
    if isinstance(rng, (np.random.Generator, np.random.BitGenerator, np.random.SeedSequence)):
        return rng
    raise TypeError(f"{name} must be None, an int seed or a numpy Generator, got {_describe(rng)}")


# ----------------------------------------------------------------------------
# the base class
# ----------------------------------------------------------------------------
class WindField:
    """Base class of wind fields; subclasses are frozen dataclasses.

    A wind field is a parametric family: :meth:`expression` builds the
    inertial wind velocity as a CasADi SX expression of time ``t`` and a
    vector of numbers, :meth:`values` gives this instance's numbers, and
    calling the field evaluates the same formula with numpy.  Two fields
    with equal :meth:`structure_key` share one expression.  Fields compare
    equal when their class, structure and numbers are equal, and ``a + b``
    is their :class:`SumWind`.

    To write one, subclass as a frozen dataclass (``eq=False``), set the
    numbers with ``self._set_numbers(array)`` in ``__post_init__`` and
    implement ``_expression(t, q)`` (CasADi) and ``_evaluate(t, q)``
    (numpy, ``t`` of shape ``(n,)`` -> ``(n, 3)``).

    Examples
    --------
    >>> w = ConstantWind((1.0, 2.0, 0.0))
    >>> w.n_params, w.values().tolist(), w.structure_key()
    (3, [1.0, 2.0, 0.0], ('ConstantWind',))
    >>> w([0.0, 5.0]).shape
    (2, 3)
    """

    _numbers: np.ndarray

    def _set_numbers(self, values) -> None:
        a = np.array(values, dtype=float).ravel()
        a.setflags(write=False)
        object.__setattr__(self, "_numbers", a)

    def values(self) -> np.ndarray:
        """The numbers of this field, in the order :meth:`expression` reads them.

        Returns
        -------
        numpy.ndarray
            Float array of length :attr:`n_params` (a copy).
        """
        return np.array(self._numbers)

    @property
    def n_params(self) -> int:
        """Number of numbers of the expression, ``len(values())``."""
        return int(self._numbers.size)

    def structure_key(self) -> tuple:
        """What changes the shape of :meth:`expression` (not its numbers).

        Returns
        -------
        tuple
            Hashable: the class name and, for :class:`DrydenWind`, the number
            of cosine components.  Fields with equal keys share one
            expression (and one compiled function).
        """
        return (type(self).__name__,)

    def expression(self, t, numbers):
        """CasADi SX expression of the inertial wind velocity.

        Parameters
        ----------
        t : casadi.SX
            Time [s], a scalar symbol (a float is accepted too).
        numbers : casadi.SX or array_like
            Length :attr:`n_params` (a column, a row or a 1-D array), laid
            out as :meth:`values`; symbols, so that other numbers (another
            seed's) can be handed to the same expression.

        Returns
        -------
        casadi.SX
            Shape ``(3, 1)``: ``(w_x, w_y, w_z)`` [m/s], z up.

        Raises
        ------
        TypeError
            ``t`` or ``numbers`` is an ``MX`` (SX only) or not numeric.
        ValueError
            ``t`` is not a scalar, or ``numbers`` has the wrong length.
        """
        return self._expression(*self._symbolic_args(t, numbers))

    def __call__(self, t) -> np.ndarray:
        """The wind velocity at time(s) ``t``, evaluated with numpy.

        Parameters
        ----------
        t : float or array_like
            Time [s] or a 1-D array of times, finite.

        Returns
        -------
        numpy.ndarray
            ``(w_x, w_y, w_z)`` [m/s]: shape ``(3,)`` for a scalar ``t``,
            ``(len(t), 3)`` for an array.
        """
        tt, scalar = _times(t)
        out = self._evaluate(tt, self._numbers)
        return out[0] if scalar else out

    # -- to implement ----------------------------------------------------------
    def _expression(self, t, q):  # pragma: no cover - abstract
        raise NotImplementedError

    def _evaluate(self, t, q):  # pragma: no cover - abstract
        raise NotImplementedError

    # -- helpers ---------------------------------------------------------------
    def _symbolic_args(self, t, numbers):
        name = type(self).__name__
        if isinstance(t, ca.MX) or isinstance(numbers, ca.MX):
            raise TypeError(f"{name}.expression: t and numbers must be casadi.SX (or numbers), "
                            "not MX")
        if isinstance(t, ca.SX):
            if t.numel() != 1:
                raise ValueError(f"{name}.expression: t must be a scalar, got shape {t.shape}")
        elif isinstance(t, ca.DM):
            if t.numel() != 1:
                raise ValueError(f"{name}.expression: t must be a scalar, got shape {t.shape}")
            t = ca.SX(t)
        else:
            t = ca.SX(_v.real(t, f"{name}.expression: t"))
        n = self.n_params
        if isinstance(numbers, ca.SX):
            if numbers.numel() != n or min(numbers.shape) > 1:
                raise ValueError(f"{name}.expression: numbers must be a vector of "
                                 f"n_params = {n} entries, got shape {numbers.shape}")
            q = ca.vec(numbers)
        else:
            if isinstance(numbers, ca.DM):
                numbers = numbers.full()
            raw = np.asarray(numbers)
            if raw.dtype.kind not in "iuf":
                raise TypeError(f"{name}.expression: numbers must be casadi.SX or real numbers, "
                                f"got {_describe(numbers)}")
            if raw.size != n or sum(d != 1 for d in raw.shape) > 1:
                raise ValueError(f"{name}.expression: numbers must be a vector of "
                                 f"n_params = {n} entries, got shape {raw.shape}")
            q = ca.SX(ca.DM(raw.astype(float).reshape(-1, 1)))
        return t, q

    def __add__(self, other):
        if not isinstance(other, WindField):
            return NotImplemented
        return SumWind(self, other)

    def __radd__(self, other):
        if isinstance(other, _numbers.Number) and not isinstance(other, bool) and other == 0:
            return self  # sum([...]) starts at 0
        return NotImplemented

    def __eq__(self, other):
        if type(self) is not type(other):
            return NotImplemented
        return (self.structure_key() == other.structure_key()
                and np.array_equal(self._numbers, other._numbers))

    def __hash__(self):
        return hash((type(self), self.structure_key(), (self._numbers + 0.0).tobytes()))


# ----------------------------------------------------------------------------
# constant wind
# ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ConstantWind(WindField):
    """A steady wind.

    Parameters
    ----------
    velocity : array_like of 3 float
        Inertial wind velocity ``(w_x, w_y, w_z)`` [m/s], z up; stored as a
        tuple of floats.  Default ``(0, 0, 0)``.

    Examples
    --------
    >>> w = ConstantWind((3.0, -1.0, 0.0))
    >>> w
    ConstantWind(velocity=(3.0, -1.0, 0.0))
    >>> w(10.0).tolist(), w.values().tolist()
    ([3.0, -1.0, 0.0], [3.0, -1.0, 0.0])
    """

    velocity: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        v = _vector3(self.velocity, "ConstantWind.velocity")
        object.__setattr__(self, "velocity", v)
        self._set_numbers(v)

    def _expression(self, t, q):
        return q[0:3] + 0 * t

    def _evaluate(self, t, q):
        return np.tile(q[0:3], (t.size, 1))


# ----------------------------------------------------------------------------
# the 1-cosine gust
# ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class GustWind(WindField):
    r"""The "1-cosine" discrete gust of MIL-F-8785C section 3.7.5 / MIL-HDBK-1797, in time.

    .. math::

       w(t) = A\,g(t), \qquad
       g(t) = \begin{cases}
         0 & t < t_0 \\
         \tfrac12\left(1 - \cos\frac{\pi (t - t_0)}{T_r}\right) & t_0 \le t < t_0 + T_r \\
         1 & t_0 + T_r \le t < t_0 + T_r + T_h \\
         \tfrac12\left(1 + \cos\frac{\pi (t - t_0 - T_r - T_h)}{T_r}\right)
           & t_0 + T_r + T_h \le t < t_0 + 2 T_r + T_h \\
         0 & \text{after}
       \end{cases}

    with ``A = amplitude``, ``t0 = start``, ``T_r = rise``, ``T_h = hold``.
    With ``hold = inf`` (the default) the gust stays at ``A``, as MATLAB's
    Discrete Wind Gust block.  Value and slope are continuous: the slope is
    zero at the start and at the end of every ramp.

    The standard writes the gust in distance, ``v = (v_m/2) (1 - cos(pi
    x/d_m))`` over the gust length ``d_m``, with ``x`` the distance flown
    into the gust.  An aircraft at airspeed ``V`` covers ``x = V (t - t0)``,
    so ``rise = d_m / V`` (``d_m = V rise``) and ``amplitude = v_m`` along
    the gust's direction.

    Parameters
    ----------
    amplitude : array_like of 3 float
        Gust velocity ``A = (A_x, A_y, A_z)`` at full strength [m/s], z up.
    start : float
        Onset ``t0`` [s].  Default 0.
    rise : float
        Ramp duration ``T_r`` [s], > 0; the fall takes as long.  Default 1.
    hold : float
        Time at full strength ``T_h`` [s], >= 0, or ``inf`` (the default):
        no fall.

    Examples
    --------
    >>> g = GustWind((4.0, 0.0, 0.0), start=1.0, rise=2.0, hold=3.0)
    >>> [round(float(g(t)[0]), 12) for t in (1.0, 2.0, 3.0, 5.0, 7.0, 8.0)]
    [0.0, 2.0, 4.0, 4.0, 2.0, 0.0]
    >>> g.values().tolist()
    [4.0, 0.0, 0.0, 1.0, 2.0, 3.0]
    """

    amplitude: tuple = (0.0, 0.0, 0.0)
    start: float = 0.0
    rise: float = 1.0
    hold: float = math.inf

    def __post_init__(self):
        a = _vector3(self.amplitude, "GustWind.amplitude")
        start = _v.real(self.start, "GustWind.start")
        rise = _v.positive(self.rise, "GustWind.rise")
        hold = _v.nonnegative(self.hold, "GustWind.hold", allow_inf=True)
        for k, v in (("amplitude", a), ("start", start), ("rise", rise), ("hold", hold)):
            object.__setattr__(self, k, v)
        self._set_numbers((*a, start, rise, hold))

    @staticmethod
    def _profile(t, start, rise, hold, cos, fmin, fmax):
        s = t - start
        up = fmax(fmin(s / rise, 1.0), 0.0)
        down = fmax(fmin((s - rise - hold) / rise, 1.0), 0.0)  # hold = inf: -inf -> 0
        return 0.5 * (1.0 - cos(math.pi * up)) - 0.5 * (1.0 - cos(math.pi * down))

    def _expression(self, t, q):
        g = self._profile(t, q[3], q[4], q[5], ca.cos, ca.fmin, ca.fmax)
        return q[0:3] * g

    def _evaluate(self, t, q):
        g = self._profile(t, q[3], q[4], q[5], np.cos, np.minimum, np.maximum)
        return g[:, None] * q[0:3][None, :]


# ----------------------------------------------------------------------------
# Dryden turbulence
# ----------------------------------------------------------------------------
def low_altitude_turbulence(altitude, wind_speed_20ft) -> tuple[tuple, tuple]:
    """Turbulence intensities and scale lengths of the MIL-F-8785C low-altitude model.

    With ``h`` the altitude and ``W20`` the wind speed at 20 ft, ``h`` in
    feet inside the formulas (MIL-F-8785C section 3.7.3.1, MIL-HDBK-1797)::

        L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)**1.2
        sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)**0.4

    The standard states the model for altitudes up to 1000 ft (quoting it
    from 10 ft); below 10 ft the formulas are used as they are (MATLAB's
    Dryden blocks hold the 10 ft values instead: pass ``10 * FOOT`` for
    those).

    Parameters
    ----------
    altitude : float
        Height above ground ``h`` [m], ``0 < h <= 1000 ft`` (304.8 m).
    wind_speed_20ft : float
        Mean wind speed at 20 ft (6.1 m), ``W20`` [m/s], >= 0.  The
        standard's light, moderate and severe turbulence are 15, 30 and
        45 knots (7.7, 15.4 and 23.2 m/s).

    Returns
    -------
    sigma : tuple of 3 float
        ``(sigma_u, sigma_v, sigma_w)`` [m/s].
    scale : tuple of 3 float
        ``(L_u, L_v, L_w)`` [m].

    Examples
    --------
    >>> sigma, scale = low_altitude_turbulence(1000 * FOOT, 10.0)
    >>> [round(s, 6) for s in sigma], [round(L / FOOT, 6) for L in scale]
    ([1.0, 1.0, 1.0], [1000.0, 1000.0, 1000.0])
    """
    h = _v.positive(altitude, "altitude")
    if h / FOOT > 1000.0 * (1.0 + 1e-12):
        raise ValueError(f"altitude must be at most 1000 ft ({LOW_ALTITUDE_CEILING:g} m), the top "
                         f"of the low-altitude model, got {h!r} m ({h / FOOT:.6g} ft)")
    w20 = _v.nonnegative(wind_speed_20ft, "wind_speed_20ft")
    h_ft = h / FOOT
    k = 0.177 + 0.000823 * h_ft
    L_uv = h_ft / k ** 1.2 * FOOT
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / k ** 0.4
    return (sigma_uv, sigma_uv, sigma_w), (L_uv, L_uv, h)


def _cdf(x, u_form):
    """Normalised spectral distribution ``F(x) = int_0^x Phi / sigma^2`` in ``x = L Omega``."""
    fu = (2.0 / math.pi) * np.arctan(x)
    fv = (2.0 * np.arctan(x) - x / (1.0 + x * x)) / math.pi
    return np.where(u_form, fu, fv)


def _tail(x, u_form):
    """``1 - F(x)``, computed without cancellation for large ``x`` (``x`` > 0)."""
    with np.errstate(divide="ignore"):
        inv = np.where(x > 0, 1.0 / np.where(x > 0, x, 1.0), np.inf)
    tu = (2.0 / math.pi) * np.arctan(inv)
    tv = (2.0 * np.arctan(inv) + x / (1.0 + x * x)) / math.pi
    return np.where(u_form, tu, tv)


def _bin_mass(lo, hi, u_form):
    """``F(hi) - F(lo)``, from ``F`` below ``x = 1`` and from the tail above."""
    return np.where(hi <= 1.0, _cdf(hi, u_form) - _cdf(lo, u_form),
                    _tail(lo, u_form) - _tail(hi, u_form))


def _draw_in_bins(lo, hi, jitter):
    """Spectral masses of the bins ``(lo, hi]`` (in ``x = L Omega``, rows ``u, v, w``,
    shape ``(3, K)``) and one point per bin drawn with density ``~ Phi``.

    The point solves ``F(x) = F(lo) + jitter (F(hi) - F(lo))`` (inverse
    transform of a uniform ``jitter``): in closed form for ``u``
    (``F = (2/pi) atan x``), by bisection for ``v, w``.  Bins below ``x = 1``
    work with ``F``, bins above with the tail ``1 - F`` (no cancellation).
    """
    u_form = np.array([True, False, False])[:, None]
    low = hi <= 1.0
    mass = _bin_mass(lo, hi, u_form)
    step = jitter * mass
    F_lo, T_lo = _cdf(lo, u_form), _tail(lo, u_form)
    # u: F = (2/pi) atan x, tail = (2/pi) atan(1/x)
    with np.errstate(divide="ignore"):
        xu = np.where(low[0], np.tan(0.5 * math.pi * (F_lo[0] + step[0])),
                      1.0 / np.tan(0.5 * math.pi * (T_lo[0] - step[0])))
    xu = np.clip(xu, lo[0], hi[0])
    # v, w: bisection on the monotone F (or tail)
    lo_v, hi_v, low_v, F_v, T_v, st = lo[1:], hi[1:], low[1:], F_lo[1:], T_lo[1:], step[1:]
    a, b = lo_v.copy(), hi_v.copy()
    for _ in range(_BISECTIONS):
        mid = 0.5 * (a + b)                                   # > 0
        y = np.where(low_v, mid, 1.0 / mid)
        r = mid / (1.0 + mid * mid)
        two_atan = 2.0 * np.arctan(y)
        gained = np.where(low_v, (two_atan - r) / math.pi - F_v, T_v - (two_atan + r) / math.pi)
        right = gained < st
        a, b = np.where(right, mid, a), np.where(right, b, mid)
    return mass, np.vstack([xu, 0.5 * (a + b)])


@dataclass(frozen=True, eq=False)
class DrydenWind(WindField):
    r"""Dryden turbulence (MIL-F-8785C), realised as a seeded sum of cosines.

    **Spectra.**  MIL-F-8785C section 3.7.2.1 gives the one-sided
    velocity spectra in spatial frequency ``Omega`` [rad/m]:

    .. math::

       \Phi_u(\Omega) = \sigma_u^2 \frac{2 L_u}{\pi} \frac{1}{1 + (L_u\Omega)^2}, \qquad
       \Phi_v(\Omega) = \sigma_v^2 \frac{L_v}{\pi}
                        \frac{1 + 3 (L_v\Omega)^2}{\left(1 + (L_v\Omega)^2\right)^2},

    and ``Phi_w`` as ``Phi_v`` with ``sigma_w, L_w``.  Taylor's
    frozen-turbulence hypothesis with reference speed ``V`` maps them to
    time: ``S(omega) = Phi(omega / V) / V`` [(m/s)^2 / (rad/s)], one-sided in
    ``omega`` [rad/s], each integrating to ``sigma^2`` (:meth:`psd`).

    **Axes.**  ``u`` (longitudinal) lies along the mean horizontal wind
    (``x`` when that is zero), ``v`` is horizontal and 90 degrees to its
    left (towards ``y`` when ``u`` is ``x``), ``w`` is vertical, up.  With
    ``(c, s)`` the unit vector of the mean horizontal wind, the field is
    ``(m_x + c u - s v, m_y + s u + c v, m_z + w)``, ``m`` the mean.

    **Realisation** (spectral representation, Shinozuka & Deodatis 1991).
    Per axis, ``n_components`` cosines:

    .. math::

       v(t) = \sum_{k=1}^{K} a_k \cos(\omega_k t + \varphi_k), \qquad
       a_k = \sqrt{2 \int_{e_{k-1}}^{e_k} S(\omega)\, d\omega}
           = \sqrt{2\, \bar S_k\, \Delta\omega_k},

    over bins ``(e_{k-1}, e_k]`` covering ``(0, omega_max]``,
    ``omega_max = 2 pi f_max``: a first bin from 0 to ``e_1 = min(0.01 V/L,
    0.01 omega_max)``, then ``K - 1`` logarithmic bins up to ``omega_max``
    (``K = 1``: one bin).  The phases ``phi_k`` are uniform on ``[0, 2
    pi)``; the frequency ``omega_k`` is drawn inside its bin ("jitter", so
    the field is not periodic) with density proportional to ``S`` there
    (inverse-transform sampling of the analytic spectral distribution).
    The amplitude is the bin's exact spectral mass (``sqrt(2 S(omega_k)
    d_omega_k)`` with ``S`` averaged over the bin), so the ensemble
    spectrum of the realisation is ``S`` itself on ``(0, omega_max]``
    (uniform jitter would give ``S`` averaged bin by bin) and 0 above, and
    its variance is

    .. math::

       \sum_k \frac{a_k^2}{2} = \int_0^{\omega_{max}} S\, d\omega
       = \sigma^2 \left(1 - \epsilon\right), \qquad
       \epsilon_u = \frac{2}{\pi}\arctan\frac{1}{x_m}, \quad
       \epsilon_{v,w} = \frac{1}{\pi}\left(2\arctan\frac{1}{x_m}
                        + \frac{x_m}{1 + x_m^2}\right),

    ``x_m = L omega_max / V``: :attr:`variance` and :attr:`tail_fraction`
    (``epsilon`` is about ``0.64/x_m`` for ``u``, ``0.95/x_m`` for ``v, w``).
    The mean is added.

    The draws come from ``numpy.random.default_rng(rng)``, never from
    global state: per axis (``u, v, w``) ``K`` uniforms for the jitter, then
    ``K`` for the phases, in one ``(2, 3, K)`` draw.  The same seed gives
    the same numbers bit for bit (on one platform; another libm may differ
    in the last bit); intensities, scales and the mean do not change the
    draws.  Every draw and size is a number of :meth:`expression`
    (:meth:`values`: the mean, ``c, s``, then per axis the ``K``
    amplitudes, frequencies and phases), only ``n_components`` is
    structural.  For a Monte-Carlo run change the seed with
    ``dataclasses.replace(field, rng=seed)``.

    Give either ``sigma`` and ``scale``, or ``altitude`` and
    ``wind_speed_20ft`` (the low-altitude model,
    :func:`low_altitude_turbulence`), not both.

    Parameters
    ----------
    mean : array_like of 3 float
        Mean inertial wind ``(m_x, m_y, m_z)`` [m/s], z up.  Default 0.
    sigma : array_like of 3 float, optional
        Intensities ``(sigma_u, sigma_v, sigma_w)`` [m/s], >= 0.
    scale : array_like of 3 float, optional
        Scale lengths ``(L_u, L_v, L_w)`` [m], > 0.
    altitude : float, optional
        Height above ground ``h`` [m], ``0 < h <= 1000 ft``, for the
        low-altitude model.
    wind_speed_20ft : float, optional
        Wind speed at 20 ft ``W20`` [m/s], >= 0, for the low-altitude model.
    airspeed : float, optional
        Reference speed ``V`` of the frozen-turbulence hypothesis [m/s],
        > 0: the speed of the air relative to the vehicle.  Default: the
        norm of ``mean``, at least :data:`MIN_REFERENCE_SPEED` (1 m/s).
    n_components : int
        Cosines per axis ``K``, >= 1 (structural).  Default 64.
    f_max : float
        Highest frequency ``f_max`` [Hz], > 0.  Default 10.
    rng : int, numpy.random.Generator or None
        Seed (>= 0) or generator of the draws.  ``None``: a fresh seed from
        the operating system's entropy, stored in the field (its repr shows
        it, so the realisation can be rebuilt).  A ``Generator`` is advanced.

    Examples
    --------
    >>> w = DrydenWind(mean=(5.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5),
    ...                scale=(50.0, 50.0, 10.0), n_components=16, f_max=2.0, rng=7)
    >>> w.n_params, w.structure_key(), w.reference_speed
    (149, ('DrydenWind', 16), 5.0)
    >>> [round(float(e), 4) for e in w.tail_fraction]        # sigma^2 beyond f_max
    [0.0051, 0.0076, 0.038]
    >>> bool(abs(w.variance[0] - 1.0 * (1 - w.tail_fraction[0])) < 1e-12)
    True
    >>> bool((w(3.0) == DrydenWind((5.0, 0.0, 0.0), (1.0, 1.0, 0.5), (50.0, 50.0, 10.0),
    ...                            n_components=16, f_max=2.0, rng=7)(3.0)).all())
    True
    """

    mean: tuple = (0.0, 0.0, 0.0)
    sigma: tuple | None = None
    scale: tuple | None = None
    altitude: float | None = None
    wind_speed_20ft: float | None = None
    airspeed: float | None = None
    n_components: int = 64
    f_max: float = 10.0
    rng: object = None

    def __post_init__(self):
        def set_(k, v):
            object.__setattr__(self, k, v)

        n = "DrydenWind"
        mean = _vector3(self.mean, f"{n}.mean")
        spectral = (self.sigma is not None, self.scale is not None)
        low = (self.altitude is not None, self.wind_speed_20ft is not None)
        if any(spectral) and any(low):
            raise ValueError(f"{n}: give either sigma and scale, or altitude and "
                             f"wind_speed_20ft (the low-altitude model), not both; got "
                             f"sigma={self.sigma!r}, scale={self.scale!r}, "
                             f"altitude={self.altitude!r}, wind_speed_20ft={self.wind_speed_20ft!r}")
        if any(spectral) and not all(spectral):
            missing = "scale" if spectral[0] else "sigma"
            raise ValueError(f"{n}.{missing} is missing: sigma and scale are given together")
        if any(low) and not all(low):
            missing = "wind_speed_20ft" if low[0] else "altitude"
            raise ValueError(f"{n}.{missing} is missing: altitude and wind_speed_20ft are "
                             "given together")
        if not any(spectral) and not any(low):
            raise ValueError(f"{n} needs sigma and scale, or altitude and wind_speed_20ft")
        if all(spectral):
            sigma = _vector3(self.sigma, f"{n}.sigma", "sigma_u, sigma_v, sigma_w")
            scale = _vector3(self.scale, f"{n}.scale", "L_u, L_v, L_w")
            for i, (s, L) in enumerate(zip(sigma, scale)):
                _v.nonnegative(s, f"{n}.sigma[{i}]")
                _v.positive(L, f"{n}.scale[{i}]")
            set_("sigma", sigma)
            set_("scale", scale)
        else:
            h = _v.positive(self.altitude, f"{n}.altitude")
            if h / FOOT > 1000.0 * (1.0 + 1e-12):
                raise ValueError(f"{n}.altitude must be at most 1000 ft "
                                 f"({LOW_ALTITUDE_CEILING:g} m), the top of the low-altitude "
                                 f"model, got {h!r} m ({h / FOOT:.6g} ft)")
            w20 = _v.nonnegative(self.wind_speed_20ft, f"{n}.wind_speed_20ft")
            set_("altitude", h)
            set_("wind_speed_20ft", w20)
            sigma, scale = low_altitude_turbulence(h, w20)
        if self.airspeed is None:
            V = max(math.sqrt(sum(m * m for m in mean)), MIN_REFERENCE_SPEED)
        else:
            V = _v.positive(self.airspeed, f"{n}.airspeed")
            set_("airspeed", V)
        K = _v.count(self.n_components, f"{n}.n_components", minimum=1)
        f_max = _v.positive(self.f_max, f"{n}.f_max")
        seed = _seed(self.rng, f"{n}.rng")
        set_("mean", mean)
        set_("n_components", K)
        set_("f_max", f_max)
        set_("rng", seed)
        object.__setattr__(self, "_sigma", np.array(sigma))
        object.__setattr__(self, "_scale", np.array(scale))
        object.__setattr__(self, "_V", V)

        # -- the draws: jitter and phases, (2, 3, K) ----------------------------
        draws = np.random.default_rng(seed).random((2, 3, K))
        jitter, phase = draws[0], 2.0 * math.pi * draws[1]

        # -- bins in x = L omega / V, per axis ---------------------------------
        sig, L = np.array(sigma), np.array(scale)
        x_max = L * (2.0 * math.pi * f_max) / V                           # (3,)
        if K == 1:
            edges = np.stack([np.zeros(3), x_max], axis=1)
        else:
            x_lo = np.minimum(_LOW_EDGE, _LOW_EDGE * x_max)
            edges = np.concatenate(
                [np.zeros((3, 1)),
                 np.stack([np.geomspace(a, b, K) for a, b in zip(x_lo, x_max)])], axis=1)
        lo, hi = edges[:, :-1], edges[:, 1:]                              # (3, K)
        mass, x = _draw_in_bins(lo, hi, jitter)
        omega = x * (V / L)[:, None]
        amp = sig[:, None] * np.sqrt(2.0 * mass)
        h = math.hypot(mean[0], mean[1])
        c, s = (mean[0] / h, mean[1] / h) if h > 0 else (1.0, 0.0)
        object.__setattr__(self, "_x_max", x_max)
        self._set_numbers(np.concatenate(
            [np.array([*mean, c, s]),
             np.stack([amp, omega, phase], axis=1).reshape(-1)]))         # per axis: a, om, ph

    # -- derived ----------------------------------------------------------------
    @property
    def sigma_uvw(self) -> np.ndarray:
        """Intensities ``(sigma_u, sigma_v, sigma_w)`` in use [m/s] (given or low-altitude)."""
        return np.array(self._sigma)

    @property
    def scale_uvw(self) -> np.ndarray:
        """Scale lengths ``(L_u, L_v, L_w)`` in use [m] (given or low-altitude)."""
        return np.array(self._scale)

    @property
    def reference_speed(self) -> float:
        """Reference speed ``V`` of the frozen-turbulence hypothesis [m/s]."""
        return float(self._V)

    @property
    def variance(self) -> np.ndarray:
        """Exact variance of the realisation per axis ``(u, v, w)``, ``sum a_k^2 / 2`` [m^2/s^2].

        Its ensemble variance over seeds at any time and its time-average of
        ``(v - mean)^2`` over an infinite record.  Equals ``sigma^2 (1 -
        tail_fraction)`` to rounding: below ``sigma^2`` by the spectrum's
        mass above ``f_max``.
        """
        return np.array([float(np.sum(a ** 2) / 2.0) for a, _, _ in self._components()])

    @property
    def tail_fraction(self) -> np.ndarray:
        """Fraction of ``sigma^2`` above ``f_max`` per axis ``(u, v, w)``, left out of the realisation.

        ``(2/pi) atan(1/x_m)`` for ``u``, ``(2 atan(1/x_m) + x_m/(1 +
        x_m^2))/pi`` for ``v, w``, ``x_m = L 2 pi f_max / V``; independent of
        ``sigma``.
        """
        return _tail(self._x_max, np.array([True, False, False]))

    def _components(self, q=None):
        q = self._numbers if q is None else q
        K = self.n_components
        out = []
        for i in range(3):
            base = 5 + 3 * K * i
            out.append((q[base:base + K], q[base + K:base + 2 * K], q[base + 2 * K:base + 3 * K]))
        return out

    def psd(self, omega) -> np.ndarray:
        """Theoretical one-sided temporal spectra ``S(omega) = Phi(omega/V)/V`` per axis.

        Parameters
        ----------
        omega : float or array_like
            Angular frequency [rad/s], >= 0; a scalar or a 1-D array.

        Returns
        -------
        numpy.ndarray
            ``(S_u, S_v, S_w)`` [(m/s)^2 / (rad/s)] in the turbulence axes:
            shape ``(3,)`` for a scalar, ``(len(omega), 3)`` for an array;
            ``integral_0^inf S d omega = sigma^2``.

        Examples
        --------
        >>> import math
        >>> w = DrydenWind(sigma=(1.0, 1.0, 1.0), scale=(10.0, 10.0, 10.0), airspeed=10.0, rng=0)
        >>> [round(float(S * math.pi), 12) for S in w.psd(0.0)]   # 2 sigma^2 L/V, sigma^2 L/V
        [2.0, 1.0, 1.0]
        """
        w, scalar = _real_1d(omega, "DrydenWind.psd: omega", "rad/s")
        if np.any(w < 0):
            raise ValueError(f"DrydenWind.psd: omega must be >= 0, got {omega!r}")
        V, L, s2 = self._V, self._scale, self._sigma ** 2
        x = w[:, None] * L[None, :] / V
        out = np.empty((w.size, 3))
        out[:, 0] = s2[0] * 2.0 * L[0] / (math.pi * V) / (1.0 + x[:, 0] ** 2)
        out[:, 1:] = (s2[1:] * L[1:] / (math.pi * V) * (1.0 + 3.0 * x[:, 1:] ** 2)
                      / (1.0 + x[:, 1:] ** 2) ** 2)
        return out[0] if scalar else out

    def structure_key(self) -> tuple:
        """What changes the shape of :meth:`expression`: the class and ``n_components``.

        Returns
        -------
        tuple
            ``("DrydenWind", n_components)``; seeds, intensities, scales,
            mean, ``V`` and ``f_max`` are numbers.
        """
        return (type(self).__name__, self.n_components)

    def _expression(self, t, q):
        c, s = q[3], q[4]
        u, v, w = (ca.dot(a, ca.cos(om * t + ph)) for a, om, ph in self._components(q))
        return ca.vertcat(q[0] + (c * u - s * v), q[1] + (s * u + c * v), q[2] + w)

    def _evaluate(self, t, q):
        c, s = q[3], q[4]
        comp = np.empty((t.size, 3))
        rows = max(1, (1 << 16) // self.n_components)  # bound the (rows, K) temporaries
        for i, (a, om, ph) in enumerate(self._components(q)):
            for j in range(0, t.size, rows):
                arg = np.multiply.outer(t[j:j + rows], om) + ph
                comp[j:j + rows, i] = (np.cos(arg) * a).sum(axis=1)
        u, v, w = comp.T
        return np.stack([q[0] + (c * u - s * v), q[1] + (s * u + c * v), q[2] + w], axis=1)

    def __repr__(self):
        def vec(v):
            return "(" + ", ".join(f"{x:g}" for x in v) + ")"

        if self.altitude is not None:
            spec = (f"altitude={self.altitude:g} m, wind_speed_20ft={self.wind_speed_20ft:g} m/s "
                    f"-> sigma={vec(self._sigma)} m/s, scale={vec(self._scale)} m")
        else:
            spec = f"sigma={vec(self._sigma)} m/s, scale={vec(self._scale)} m"
        rng = self.rng if isinstance(self.rng, int) else type(self.rng).__name__
        return (f"DrydenWind(mean={vec(self.mean)} m/s, {spec}, V={self._V:g} m/s"
                f"{'' if self.airspeed is not None else ' (from the mean)'}, "
                f"n_components={self.n_components}, f_max={self.f_max:g} Hz, rng={rng})")


# ----------------------------------------------------------------------------
# sums
# ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False, init=False)
class SumWind(WindField):
    """The sum of wind fields (mean + gust + turbulence, ...).

    ``a + b`` of two fields is ``SumWind(a, b)``; nested sums are flattened,
    and ``sum(fields)`` works.  The numbers are the parts' numbers one after
    the other; the structure is the parts' structures in order.

    Parameters
    ----------
    *fields : WindField
        At least one field.

    Examples
    --------
    >>> w = ConstantWind((1.0, 0.0, 0.0)) + GustWind((0.0, 0.0, -2.0), rise=1.0)
    >>> w(5.0).tolist(), w.n_params
    ([1.0, 0.0, -2.0], 9)
    >>> w.structure_key()
    ('SumWind', ('ConstantWind',), ('GustWind',))
    """

    fields: tuple

    def __init__(self, *fields):
        parts = []
        for i, f in enumerate(fields):
            if not isinstance(f, WindField):
                raise TypeError(f"SumWind.fields[{i}] must be a WindField, got {_describe(f)}")
            parts.extend(f.fields if isinstance(f, SumWind) else (f,))
        if not parts:
            raise ValueError("SumWind.fields: give at least one wind field")
        object.__setattr__(self, "fields", tuple(parts))
        self._set_numbers(np.concatenate([f._numbers for f in parts]))

    def structure_key(self) -> tuple:
        """The parts' structures, in order.

        Returns
        -------
        tuple
            ``("SumWind", key_1, key_2, ...)``.
        """
        return (type(self).__name__, *(f.structure_key() for f in self.fields))

    def _slices(self):
        i = 0
        for f in self.fields:
            yield f, slice(i, i + f.n_params)
            i += f.n_params

    def _expression(self, t, q):
        out = ca.SX.zeros(3, 1)
        for f, sl in self._slices():
            out = out + f._expression(t, q[sl])
        return out

    def _evaluate(self, t, q):
        out = np.zeros((t.size, 3))
        for f, sl in self._slices():
            out = out + f._evaluate(t, q[sl])
        return out

    def __repr__(self):
        return "SumWind(" + ", ".join(repr(f) for f in self.fields) + ")"
