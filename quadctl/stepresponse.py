"""Step-response metrics with MATLAB ``stepinfo`` semantics.

:func:`stepinfo` measures a response relative to the *change* from its
initial value ``yinit`` to its final value ``yfinal``, as MATLAB's
``stepinfo`` does, so a 15 deg -> 0 deg attitude recovery, a 3 m -> 4 m
climb and a downward step are all measured correctly.  python-control's
``step_info`` (0.10.2) measures from zero and relative to ``|yfinal|``; it
gets such responses wrong (see ``tests/test_stepresponse.py`` for the named
cases) and is not used here.

The comparison tables of the thesis's chapter 5 (Tables 5.1-5.14) are built
from these metrics by :func:`quadctl.tables.compare`.

The definitions follow MATLAB's reference pages for ``stepinfo`` and
``lsiminfo`` (Control System Toolbox):

* RiseTime: time to go from ``RT[0]`` to ``RT[1]`` (default 10 % to 90 %) of
  the way from ``yinit`` to ``yfinal``;
* TransientTime: first time ``T`` such that
  ``|y(t) - yfinal| <= ST * emax`` for all ``t >= T``, with ``emax`` the
  largest error ``|y(t) - yfinal|``;
* SettlingTime: first time ``T`` such that
  ``|y(t) - yfinal| <= ST * |yfinal - yinit|`` for all ``t >= T``;
* Overshoot / Undershoot: from the normalised response
  ``yn = (y - yinit) / (yfinal - yinit)``, ``100 max(0, max(yn) - 1)`` and
  ``100 max(0, -min(yn))``;
* Peak: largest ``|y(t) - yinit|``; PeakTime: when it happens.

Beyond MATLAB's fields, :class:`StepInfo` carries two that read a
*recovery* (a return from an initial offset to 0, such as a 15 deg -> 0 deg
attitude recovery) without surprises: ``MaxError`` (largest
``|y(t) - yfinal|``, the initial offset on a recovery) and ``MaxExcursion``
(largest distance past ``yfinal`` in the direction of the change), each
with its time.  On a recovery MATLAB's ``Peak`` is the largest
``|y - yinit|``, which is the initial offset plus the deepest crossing past
0, reached whenever that crossing is deepest -- possibly long after
settling; the repr of a recovery says so.  Every value carries the unit of
its signal (``StepInfo.unit``: rad or m for the channels of
:mod:`quadctl.channels`), and the repr shows angles in degrees as well.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
import dataclasses
from dataclasses import dataclass

import numpy as np

from . import _validate as _v
from . import channels as _channels

__all__ = ["stepinfo", "StepInfo"]


# ---------------------------------------------------------------------------
# StepInfo
# ---------------------------------------------------------------------------

#: MATLAB field names, in MATLAB's order, plus the thesis's 4th table row.
_METRICS = (
    "RiseTime",
    "TransientTime",
    "SettlingTime",
    "SettlingMin",
    "SettlingMax",
    "Overshoot",
    "Undershoot",
    "Peak",
    "PeakTime",
    "SteadyStateError",
)
#: quadctl's recovery-aware fields (not MATLAB's), after MATLAB's in ``to_dict(extra=True)``.
_EXTRA = ("MaxError", "MaxErrorTime", "MaxExcursion", "MaxExcursionTime")
_TIME_METRICS = ("RiseTime", "TransientTime", "SettlingTime", "PeakTime", "MaxErrorTime",
                 "MaxExcursionTime")
_PERCENT_METRICS = ("Overshoot", "Undershoot")

_NAN = float("nan")


@dataclass(frozen=True)
class StepInfo:
    """Step-response characteristics of one signal (MATLAB ``stepinfo``).

    All characteristics are measured relative to the change from `yinit`
    to `yfinal`.  A characteristic that does not exist for the response
    (it never rises, never settles, the change is zero, the run diverged)
    is NaN, and `reason` says why.  Times are on the time axis of the data
    (the step is taken to be applied at ``t[0]``, which is 0 for
    simulations and LTI step responses); values are in the units of the
    signal, `unit` (rad for the attitude channels of a quadctl simulation,
    m for altitude; the repr adds degrees for angles).

    The first nine characteristics are MATLAB's (same names, same
    definitions); `SteadyStateError` is quadctl's (MATLAB's ``stepinfo``
    has no such field: reference minus the last sample, the thesis's fourth
    table row).  The four after them (`MaxError`, `MaxErrorTime`,
    `MaxExcursion`, `MaxExcursionTime`) are quadctl's, for recoveries
    (:attr:`is_recovery`): on a return from an initial offset to 0, MATLAB's
    `Peak` is the largest ``|y - yinit|`` -- the offset plus the deepest
    crossing past 0 -- and `PeakTime` is when that crossing is deepest,
    possibly long after the response settled.  `MaxExcursion` is that
    crossing alone, `MaxError` the offset.

    Attributes
    ----------
    RiseTime : float
        Time [s] to go from ``rise_limits[0]`` to ``rise_limits[1]``
        (default 10 % to 90 %) of the way from `yinit` to `yfinal`.  Both
        crossing instants are linearly interpolated between samples; the
        lower one is the last upward crossing of the lower limit before the
        response first reaches the upper limit (for a response that starts
        above the lower limit, ``t[0]``).
    TransientTime : float
        First time [s] ``T`` such that ``|y(t) - yfinal| <= ST * emax`` for
        all ``t >= T``, where ``emax = max |y(t) - yfinal|`` and ``ST`` is
        `settling_threshold` (interpolated between samples).
    SettlingTime : float
        First time [s] ``T`` such that
        ``|y(t) - yfinal| <= ST * |yfinal - yinit|`` for all ``t >= T``
        (interpolated between samples).  NaN if the response is still
        outside the band at the last sample.
    SettlingMin, SettlingMax : float
        Smallest / largest sample of ``y`` once the response has risen,
        i.e. from the first sample at or past ``rise_limits[1]`` of the
        change on.  Signal units.
    Overshoot : float
        Percentage [%] of ``|yfinal - yinit|`` by which the response goes
        beyond `yfinal` in the direction of the change,
        ``100 max(0, max(yn) - 1)`` with
        ``yn = (y - yinit) / (yfinal - yinit)``.
    Undershoot : float
        Percentage [%] of ``|yfinal - yinit|`` by which the response goes
        the wrong way (beyond `yinit`, against the change),
        ``100 max(0, -min(yn))``.
    Peak : float
        Largest deviation ``|y(t) - yinit|`` over the samples (MATLAB's
        definition; equal to ``max |y|`` when ``yinit = 0``).  Signal units.
        On a recovery to 0 it is ``|yinit|`` plus the deepest crossing past
        0 (see `MaxExcursion`).
    PeakTime : float
        Time [s] of the first sample where `Peak` is reached.
    SteadyStateError : float
        Reference minus last sample, ``yfinal_ref - y[-1]`` (signal units):
        for a simulation the channel's reference at the end of the run, for
        data and LTI systems `yfinal`.  0 when `yfinal` defaulted to the last
        sample.  The thesis's "steady state error" table row.
    MaxError : float
        Largest error ``|y(t) - yfinal|`` over the samples (signal units):
        the initial offset ``|yinit - yfinal|`` unless the response first
        moves away from `yfinal`.  (quadctl's field, not MATLAB's.)
    MaxErrorTime : float
        Time [s] of the first sample where `MaxError` is reached.
    MaxExcursion : float
        Largest distance past `yfinal` in the direction of the change,
        ``max(0, max((y - yfinal) sign(yfinal - yinit)))`` (signal units):
        the overshoot as a value, ``Overshoot / 100 * |yfinal - yinit|``;
        on a recovery to 0, how far the response crossed 0.  NaN for a zero
        change.  (quadctl's field, not MATLAB's.)
    MaxExcursionTime : float
        Time [s] of the first sample where `MaxExcursion` is reached; NaN
        when the response never goes past `yfinal`.
    yinit, yfinal : float
        Initial and final values the characteristics are relative to.
    settling_threshold : float
        Fraction ``ST`` used for `TransientTime` and `SettlingTime`.
    rise_limits : tuple of float
        Fractions of the change between which `RiseTime` is measured.
    channel : str or None
        Name of the signal (state name, output label), if known.
    unit : str
        Unit of the signal's values (``"rad"``, ``"m"``), ``""`` if unknown:
        from :mod:`quadctl.channels` when `channel` names a channel, else as
        passed to :func:`stepinfo`.  Times are in s, percentages in %.
    reason : str
        Empty when every characteristic exists; otherwise a human-readable
        account of the NaN fields ("never settled ...", "unstable (t = 3.21
        s)").
    unstable : bool
        True if the response diverged (all characteristics NaN).
    t_unstable : float or None
        Time [s] at which the divergence was detected, if known.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 10001)
    >>> s = stepinfo(1.0 - np.exp(-t), t, yfinal=1.0)
    >>> round(s.RiseTime, 4), round(s.SettlingTime, 4)   # ln 9, ln 50
    (2.1972, 3.912)
    >>> s["Overshoot"]
    0.0

    A 15 deg -> 0 deg roll recovery (second order, 5 % overshoot) with its
    unit; the repr explains Peak and gives the recovery's fields:

    >>> zeta, wn = 0.69, 4.0
    >>> wd = wn * np.sqrt(1 - zeta**2)
    >>> step = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    >>> r = stepinfo(np.deg2rad(15) * (1 - step), t, yfinal=0.0, unit="rad")
    >>> print(r)
    StepInfo(yinit=0.2618 rad (15 deg), yfinal=0 rad (0 deg), ST=2 %, RT=10-90 %)
              RiseTime: 0.52402 s
         TransientTime: 1.4988 s
          SettlingTime: 1.4988 s
           SettlingMin: -0.013102 rad (-0.7507 deg)
           SettlingMax: 0.025954 rad (1.487 deg)
             Overshoot: 5.0044 %
            Undershoot: 0 %
                  Peak: 0.2749 rad (15.75 deg)
              PeakTime: 1.085 s
      SteadyStateError: 3.7181e-13 rad (2.13e-11 deg)
      recovery to 0: Peak is MATLAB's largest |y - yinit|, the start plus the crossing past 0
              MaxError: 0.2618 rad (15 deg)
          MaxErrorTime: 0 s
          MaxExcursion: 0.013102 rad (0.7507 deg)
      MaxExcursionTime: 1.085 s

    (Analytic: overshoot ``100 exp(-zeta pi / sqrt(1 - zeta^2))`` = 5.0044 %
    at ``pi / wd`` = 1.0851 s, i.e. a crossing of 0.0131 rad past 0.)
    """

    RiseTime: float = _NAN
    TransientTime: float = _NAN
    SettlingTime: float = _NAN
    SettlingMin: float = _NAN
    SettlingMax: float = _NAN
    Overshoot: float = _NAN
    Undershoot: float = _NAN
    Peak: float = _NAN
    PeakTime: float = _NAN
    SteadyStateError: float = _NAN
    yinit: float = _NAN
    yfinal: float = _NAN
    settling_threshold: float = 0.02
    rise_limits: tuple[float, float] = (0.1, 0.9)
    channel: str | None = None
    reason: str = ""
    unstable: bool = False
    t_unstable: float | None = None
    MaxError: float = _NAN
    MaxErrorTime: float = _NAN
    MaxExcursion: float = _NAN
    MaxExcursionTime: float = _NAN
    unit: str = ""

    @property
    def is_recovery(self) -> bool:
        """Whether the response is a recovery: a nonzero change that ends at 0,
        ``|yfinal| <= settling_threshold * |yfinal - yinit|`` (e.g. 15 deg ->
        0 deg).  Then the repr explains `Peak` and lists the recovery fields.

        Examples
        --------
        >>> import numpy as np
        >>> t = np.linspace(0.0, 5.0, 501)
        >>> stepinfo(0.26 * np.exp(-t), t, yfinal=0.0).is_recovery
        True
        >>> stepinfo(1 - np.exp(-t), t, yfinal=1.0).is_recovery
        False
        """
        change = self.yfinal - self.yinit
        return bool(math.isfinite(change) and change != 0.0
                    and abs(self.yfinal) <= self.settling_threshold * abs(change))

    def to_dict(self, extra: bool = False) -> dict[str, float]:
        """The characteristics as a dict with MATLAB's field names.

        Parameters
        ----------
        extra : bool, optional
            Also quadctl's recovery fields ``MaxError, MaxErrorTime,
            MaxExcursion, MaxExcursionTime`` (after MATLAB's).

        Returns
        -------
        dict
            Keys ``RiseTime, TransientTime, SettlingTime, SettlingMin,
            SettlingMax, Overshoot, Undershoot, Peak, PeakTime,
            SteadyStateError`` (in that order), float values (NaN where
            undefined); the values in the signal's `unit`, times in s,
            percentages in %.

        Examples
        --------
        >>> list(StepInfo().to_dict())[:3]
        ['RiseTime', 'TransientTime', 'SettlingTime']
        >>> list(StepInfo().to_dict(extra=True))[-2:]
        ['MaxExcursion', 'MaxExcursionTime']
        """
        names = _METRICS + _EXTRA if extra else _METRICS
        return {name: float(getattr(self, name)) for name in names}

    def __getitem__(self, key: str) -> float:
        """``info["RiseTime"]``: dict-style access to the characteristics."""
        if key not in _METRICS + _EXTRA:
            raise KeyError(f"{key!r} is not a StepInfo characteristic; use one of "
                           f"{_METRICS + _EXTRA}")
        return float(getattr(self, key))

    def _value(self, v: float) -> str:
        """A value in the signal's unit, and in the display unit if that differs."""
        if math.isnan(v):
            return "NaN"
        if not self.unit:
            return f"{v:.5g}"
        shown, scale = _display_unit(self.unit)
        text = f"{v:.5g} {self.unit}"
        return text if shown == self.unit else f"{text} ({v * scale:.4g} {shown})"

    def _format(self, name: str) -> str:
        v = float(getattr(self, name))
        if math.isnan(v):
            return "NaN"
        if name in _TIME_METRICS:
            return f"{v:.5g} s"
        if name in _PERCENT_METRICS:
            return f"{v:.5g} %"
        return self._value(v)

    def _lines(self) -> list[tuple[str, str]]:
        out = [(name, self._format(name)) for name in _METRICS]
        if self.is_recovery and not self.unstable:
            out.append(("", _RECOVERY_NOTE))
            out += [(name, self._format(name)) for name in _EXTRA]
        return out

    def __repr__(self) -> str:
        head = "StepInfo("
        head += ", ".join(
            p
            for p in (
                f"channel={self.channel!r}" if self.channel is not None else "",
                f"yinit={self._value(self.yinit)}",
                f"yfinal={self._value(self.yfinal)}",
                f"ST={_pct(self.settling_threshold)} %",
                f"RT={_pct(self.rise_limits[0])}-{_pct(self.rise_limits[1])} %",
            )
            if p
        )
        head += ")"
        width = max(len(n) for n in _METRICS + _EXTRA)
        body = [f"  {name:>{width}}: {val}" if name else f"  {val}" for name, val in self._lines()]
        if self.reason:
            body.append(f"  {'reason':>{width}}: {self.reason}")
        return "\n".join([head, *body])

    def _repr_html_(self) -> str:
        cap = html.escape(
            f"StepInfo {self.channel or ''} (yinit = {self._value(self.yinit)}, "
            f"yfinal = {self._value(self.yfinal)})"
        )
        rows = "".join(
            f"<tr><th style='text-align:left'>{n}</th><td>{html.escape(v)}</td></tr>" if n
            else f"<tr><td colspan='2'><em>{html.escape(v)}</em></td></tr>"
            for n, v in self._lines()
        )
        if self.reason:
            rows += f"<tr><th style='text-align:left'>reason</th><td>{html.escape(self.reason)}</td></tr>"
        return f"<table><caption>{cap}</caption>{rows}</table>"


_RECOVERY_NOTE = ("recovery to 0: Peak is MATLAB's largest |y - yinit|, "
                  "the start plus the crossing past 0")


def _display_unit(unit: str) -> tuple[str, float]:
    """(display unit, factor) of a signal unit, from the channel table (rad -> deg)."""
    for c in _channels.CHANNELS:
        if c.unit == unit:
            return c.display_unit, c.scale
    return unit, 1.0


def _unit_of(name) -> str:
    """The unit of a channel name or alias (``"roll"`` -> ``"rad"``); ``""`` otherwise."""
    if not isinstance(name, str):
        return ""
    for n in (name, name.lower()):
        try:
            return _channels.channel(n).unit
        except ValueError:
            pass
    return ""


def _pct(x: float) -> str:
    """0.02 -> '2', 0.005 -> '0.5' (percent, no trailing zeros)."""
    return f"{100.0 * x:.6g}"


# ---------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------


def _check_options(settling_threshold, rise_limits) -> tuple[float, tuple[float, float]]:
    try:
        st = _v.real(settling_threshold, "settling_threshold")
    except TypeError:
        raise TypeError(
            f"settling_threshold must be a number in (0, 1), got {settling_threshold!r}"
        ) from None
    except ValueError:
        st = _NAN
    if not (0.0 < st < 1.0):
        raise ValueError(f"settling_threshold must be in (0, 1), got {settling_threshold!r}")
    try:
        if isinstance(rise_limits, (str, bytes)) or len(rise_limits) != 2:
            raise ValueError
        lo, hi = (_v.real(v, "rise_limits") for v in rise_limits)
    except (TypeError, ValueError):
        raise ValueError(
            f"rise_limits must be a pair (lower, upper) of fractions, got {rise_limits!r}"
        ) from None
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(
            "rise_limits must satisfy 0 <= lower < upper <= 1 (increasing, within [0, 1]), "
            f"got {rise_limits!r}"
        )
    return st, (lo, hi)


def _check_time(t, n_samples: int | None = None) -> np.ndarray:
    if t is None:
        raise ValueError("t is required when data is an array of samples (got t=None)")
    if np.iscomplexobj(t):
        raise TypeError("t must be real")
    try:
        t = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"t must be a 1-D array of times, got {type(t).__name__}") from None
    t = np.squeeze(t) if t.ndim > 1 else t
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D, got shape {t.shape}")
    if t.size < 2:
        raise ValueError(f"t must have at least 2 samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"t must be finite; t[{k}] = {t[k]}")
    d = np.diff(t)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0])
        raise ValueError(
            f"t must be strictly increasing; t[{k + 1}] = {t[k + 1]:.6g} <= t[{k}] = {t[k]:.6g}"
        )
    if n_samples is not None and t.size != n_samples:
        raise ValueError(f"length mismatch: y has {n_samples} samples but t has {t.size}")
    return t


def _check_series(y, t: np.ndarray, name: str = "y") -> None:
    bad = ~np.isfinite(y)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        what = "NaN" if np.isnan(y[k]) else "inf"
        raise ValueError(
            f"{name} contains {what} at index {k} (t = {t[k]:.6g}); "
            f"{int(bad.sum())} non-finite sample(s) in all"
        )


def _as_scalar(value, name: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, Mapping):
        raise TypeError(f"{name} as a mapping channel -> value needs a SimulationResult or "
                        f"2-D data with a list of channel names, got {value!r}")
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    if np.iscomplexobj(value):
        raise TypeError(f"{name} must be real, got {value!r}")
    try:
        v = float(np.asarray(value, dtype=float).reshape(()))
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real scalar, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _per_channel(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Broadcast a scalar / array option to `shape` (object array, None kept)."""
    out = np.empty(shape, dtype=object)
    if value is None:
        out[...] = None
        return out
    if np.ndim(value) == 0:
        out[...] = _as_scalar(value, name)
        return out
    arr = np.asarray(value, dtype=object)
    try:
        if arr.size == math.prod(shape):
            arr = arr.reshape(shape)
        arr = np.broadcast_to(arr, shape)
    except ValueError:
        raise ValueError(f"{name} must be a scalar or have shape {shape}, got shape {arr.shape}") from None
    for idx in np.ndindex(shape):
        out[idx] = None if arr[idx] is None else _as_scalar(arr[idx], name)
    return out


# ---------------------------------------------------------------------------
# The core computation on one validated series
# ---------------------------------------------------------------------------


def _crossing(t, y, k: int, level: float) -> float:
    """Time where the segment (t[k], y[k]) -> (t[k+1], y[k+1]) meets `level`."""
    y0, y1 = y[k], y[k + 1]
    if y1 == y0:
        return float(t[k + 1])
    frac = (level - y0) / (y1 - y0)
    frac = min(max(frac, 0.0), 1.0)
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _settle(t, y, yfinal: float, band: float) -> float:
    """First time after which |y - yfinal| <= band for good (interpolated)."""
    outside = np.flatnonzero(np.abs(y - yfinal) > band)
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k == y.size - 1:
        return _NAN
    level = yfinal + math.copysign(band, y[k] - yfinal)
    return _crossing(t, y, k, level)


def _core(
    t: np.ndarray,
    y: np.ndarray,
    yinit: float,
    yfinal: float,
    st: float,
    rt: tuple[float, float],
    yref: float,
    channel: str | None,
) -> StepInfo:
    reasons: list[str] = []
    err = np.abs(y - yfinal)
    emax = float(err.max())
    transient = _settle(t, y, yfinal, st * emax)
    if math.isnan(transient):
        reasons.append(
            f"TransientTime: still outside the {_pct(st)} % peak-error band at the end of the data "
            f"(t = {t[-1]:.4g} s)"
        )
    kpk = int(np.argmax(np.abs(y - yinit)))
    kerr = int(np.argmax(err))
    common = dict(
        TransientTime=transient,
        Peak=float(abs(y[kpk] - yinit)),
        PeakTime=float(t[kpk]),
        SteadyStateError=float(yref - y[-1]),
        MaxError=emax,
        MaxErrorTime=float(t[kerr]),
        yinit=float(yinit),
        yfinal=float(yfinal),
        settling_threshold=st,
        rise_limits=rt,
        channel=channel,
        unit=_unit_of(channel),
    )
    change = yfinal - yinit
    if change == 0.0 or abs(change) <= 4 * np.finfo(float).eps * max(abs(yinit), abs(yfinal)):
        reasons.insert(
            0,
            f"zero change (yfinal = yinit = {yinit:.6g}): rise and settling times, "
            "overshoot and undershoot are undefined",
        )
        return StepInfo(**common, reason="; ".join(reasons))

    yn = (y - yinit) / change
    past = (y - yfinal) * math.copysign(1.0, change)
    kex = int(np.argmax(past))
    excursion = max(0.0, float(past[kex]))
    common.update(MaxExcursion=excursion,
                  MaxExcursionTime=float(t[kex]) if excursion > 0.0 else _NAN)
    lo, hi = rt
    above = np.flatnonzero(yn >= hi)
    rise = smin = smax = _NAN
    if above.size == 0:
        reasons.append(
            f"RiseTime, SettlingMin, SettlingMax: never reached {_pct(hi)} % of the change "
            f"from {yinit:.6g} to {yfinal:.6g} (reached {100 * float(yn.max()):.3g} %)"
        )
    else:
        khi = int(above[0])
        t_hi = float(t[0]) if khi == 0 else _crossing(t, yn, khi - 1, hi)
        below = np.flatnonzero(yn[: khi + 1] < lo)
        t_lo = float(t[0]) if below.size == 0 else _crossing(t, yn, int(below[-1]), lo)
        rise = t_hi - t_lo
        smin = float(y[khi:].min())
        smax = float(y[khi:].max())

    settling = _settle(t, y, yfinal, st * abs(change))
    if math.isnan(settling):
        reasons.append(
            f"SettlingTime: never settled within the {_pct(st)} % band around {yfinal:.6g} "
            f"(|error| = {float(err[-1]):.3g} at the last sample, t = {t[-1]:.4g} s)"
        )
    return StepInfo(
        RiseTime=rise,
        SettlingTime=settling,
        SettlingMin=smin,
        SettlingMax=smax,
        Overshoot=float(100.0 * max(0.0, float(yn.max()) - 1.0)),
        Undershoot=float(100.0 * max(0.0, -float(yn.min()))),
        reason="; ".join(reasons),
        **common,
    )


def _unstable_info(st, rt, channel, t_unstable, why: str | None = None) -> StepInfo:
    if why is None:
        why = "unstable" if t_unstable is None else f"unstable (t = {t_unstable:.3g} s)"
    return StepInfo(
        settling_threshold=st,
        rise_limits=rt,
        channel=channel,
        unit=_unit_of(channel),
        reason=why,
        unstable=True,
        t_unstable=None if t_unstable is None else float(t_unstable),
    )


def _series_info(t, y, yinit, yfinal, st, rt, channel, name="y") -> StepInfo:
    _check_series(y, t, name)
    y0 = float(y[0]) if yinit is None else yinit
    yf = float(y[-1]) if yfinal is None else yfinal
    return _core(t, y, y0, yf, st, rt, yref=yf, channel=channel)


# ---------------------------------------------------------------------------
# Input kinds
# ---------------------------------------------------------------------------

def _canonical(name):
    """The state name of a channel name or alias (``"roll"`` -> ``"phi"``); other
    names (signals that are not channels) are returned as they are."""
    if not isinstance(name, str):
        return name
    for n in (name, name.lower()):
        try:
            return _channels.state_name(n)
        except ValueError:
            pass
    return name


def _names_of(state: str) -> tuple[str, ...]:
    """Every name a mapping keyed by channel may use for `state`."""
    try:
        return _channels.channel(state).names
    except ValueError:
        return (state,)


def _is_simresult(obj) -> bool:
    return all(hasattr(obj, a) for a in ("t", "channels", "reference", "__getitem__"))


def _channel_mapping(value, name: str, available) -> object:
    """Check a per-channel mapping's keys against the channels of a result.

    Returns ``value`` unchanged unless it is a mapping; a mapping becomes
    state name -> value, and a key that names no channel of the result
    raises ``ValueError`` naming it and the valid names.
    """
    if not isinstance(value, Mapping):
        return value
    states = [_canonical(c) for c in available]
    valid = [n for c in states for n in _names_of(c)]

    def resolve(k):
        c = _canonical(k)
        if c not in states:
            raise ValueError(k)
        return c

    return _v.mapping_keys(value, name, valid, resolve=resolve)


def _first_nonfinite_time(res, available) -> float | None:
    """Time of the first non-finite sample of a result that was not flagged as
    diverged (any channel, or the full state ``res.x`` if it has one): from then
    on the whole run is invalid, so every channel of it is unstable."""
    t = np.asarray(res.t, dtype=float).reshape(-1)
    first = None
    arrays = []
    x = getattr(res, "x", None)
    if isinstance(x, np.ndarray) and x.ndim == 2 and x.shape[0] == t.size:
        arrays.append(x)
    for c in available:
        try:
            y = np.asarray(res[c], dtype=float).reshape(t.size, -1)
        except (KeyError, IndexError, ValueError, TypeError):
            continue
        arrays.append(y)
    for a in arrays:
        bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
        if bad.size and (first is None or bad[0] < first):
            first = int(bad[0])
    return None if first is None else float(t[first])


def _simresult_info(res, channel, yfinal, yinit, st, rt):
    available = [str(c) for c in res.channels]
    yfinal = _channel_mapping(yfinal, "yfinal", available)
    yinit = _channel_mapping(yinit, "yinit", available)
    diverged = bool(getattr(res, "diverged", False))
    t_div = getattr(res, "t_diverged", None)
    if not diverged:
        t_div = _first_nonfinite_time(res, available)
        diverged = t_div is not None
    if diverged:
        t = np.asarray(res.t, dtype=float).reshape(-1)  # may be a single sample
        if t_div is None and t.size:
            t_div = float(t[-1])
    else:
        t = _check_time(res.t)
    if channel is None:
        names = [str(c) for c in res.channels]
        single = False
    elif isinstance(channel, str):
        names, single = [channel], True
    elif isinstance(channel, Sequence):
        names, single = [str(c) for c in channel], False
    else:
        raise TypeError(f"channel must be None, a channel name or a list of names, got {channel!r}")

    def opt(value, name, ch):
        if isinstance(value, Mapping):
            return _as_scalar(value[ch], f"{name}[{ch!r}]") if ch in value else None
        return _as_scalar(value, name)

    states = [_canonical(c) for c in available]
    out: dict[str, StepInfo] = {}
    for raw in names:
        ch = _canonical(raw)
        if diverged:
            if ch not in states:
                raise ValueError(
                    f"channel {raw!r} is not in this result; available: {tuple(res.channels)} "
                    f"(channel names and aliases: {', '.join(_channels.aliases())})"
                )
            out[ch] = _unstable_info(st, rt, ch, t_div)
            continue
        try:
            y = np.asarray(res[ch], dtype=float).reshape(-1)
        except (KeyError, IndexError, ValueError, TypeError):
            raise ValueError(
                f"channel {raw!r} is not in this result; available: {tuple(res.channels)} "
                f"(channel names and aliases: {', '.join(_channels.aliases())})"
            ) from None
        if y.size != t.size:
            raise ValueError(f"length mismatch: channel {ch!r} has {y.size} samples but t has {t.size}")
        bad = ~np.isfinite(y)
        if np.any(bad):  # a run that blew up without being flagged
            out[ch] = _unstable_info(st, rt, ch, float(t[int(np.flatnonzero(bad)[0])]))
            continue
        yf = opt(yfinal, "yfinal", ch)
        if yf is None:
            ref = np.asarray(res.reference(ch), dtype=float).reshape(-1)
            yf = float(ref[-1])
            if not math.isfinite(yf):
                raise ValueError(f"reference of channel {ch!r} is not finite at the end of the run")
        y0 = opt(yinit, "yinit", ch)
        y0 = float(y[0]) if y0 is None else y0
        out[ch] = _core(t, y, y0, yf, st, rt, yref=yf, channel=ch)
    return out[_canonical(names[0])] if single else out


def _array_info(data, t, channel, yfinal, yinit, st, rt):
    if np.iscomplexobj(data):
        raise TypeError("data must be real-valued")
    try:
        y = np.asarray(data, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"cannot interpret data of type {type(data).__name__} as an array of samples"
        ) from None
    if y.ndim == 1:
        t = _check_time(t, y.size)
        return _series_info(
            t, y, _as_scalar(yinit, "yinit"), _as_scalar(yfinal, "yfinal"), st, rt,
            None if channel is None else str(channel),
        )
    if y.ndim != 2:
        raise ValueError(f"data must be 1-D (n,) or 2-D (n_samples, n_channels), got shape {y.shape}")
    if t is not None and np.size(t) == y.shape[1] and y.shape[0] != y.shape[1]:
        raise ValueError(
            f"length mismatch: data has shape {y.shape} but t has {np.size(t)} samples; "
            "2-D data must be (n_samples, n_channels) - transpose it"
        )
    t = _check_time(t, y.shape[0])
    m = y.shape[1]
    if isinstance(yfinal, Mapping) or isinstance(yinit, Mapping):
        if isinstance(channel, str) or not isinstance(channel, Sequence) or len(channel) != m:
            raise TypeError("yfinal/yinit as a mapping name -> value needs channel= a list of "
                            f"the {m} column names")
        cols = [str(c) for c in channel]

        def as_list(v, name):
            if not isinstance(v, Mapping):
                return v
            v = _v.mapping_keys(v, name, cols)
            return [v.get(c) for c in cols]

        yfinal, yinit = as_list(yfinal, "yfinal"), as_list(yinit, "yinit")
    yfs = _per_channel(yfinal, (m,), "yfinal")
    y0s = _per_channel(yinit, (m,), "yinit")
    if isinstance(channel, (int, np.integer)):
        j = int(channel)
        if not -m <= j < m:
            raise ValueError(f"channel index {channel} out of range for {m} channels")
        return _series_info(t, y[:, j], y0s[j], yfs[j], st, rt, str(j % m), f"y[:, {j % m}]")
    if channel is None:
        return [_series_info(t, y[:, j], y0s[j], yfs[j], st, rt, None, f"y[:, {j}]") for j in range(m)]
    if isinstance(channel, str) or not isinstance(channel, Sequence):
        raise TypeError(
            "for 2-D data, channel must be None, a column index or a list of n_channels names, "
            f"got {channel!r}"
        )
    if len(channel) != m:
        raise ValueError(f"channel has {len(channel)} names but data has {m} columns")
    return {
        str(name): _series_info(t, y[:, j], y0s[j], yfs[j], st, rt, str(name), f"y[:, {j}]")
        for j, name in enumerate(channel)
    }


def _select(one, ny: int, nu: int, labels, channel):
    """Arrange ``one(i, j)`` (output i, input/trace j) as `channel` asks."""
    out_labels, in_labels = labels

    def out_index(c):
        if isinstance(c, (int, np.integer)):
            if not -ny <= int(c) < ny:
                raise ValueError(f"channel index {c} out of range for {ny} outputs")
            return int(c) % ny
        if isinstance(c, str) and c in out_labels:
            return out_labels.index(c)
        raise ValueError(f"channel {c!r} is not an output; outputs are {out_labels}")

    if channel is None:
        if ny == 1 and nu == 1:
            return one(0, 0)
        return [[one(i, j) for j in range(nu)] for i in range(ny)]
    if isinstance(channel, tuple) and len(channel) == 2:
        i, j = out_index(channel[0]), channel[1]
        if isinstance(j, str):
            if j not in in_labels:
                raise ValueError(f"input {j!r} is not one of {in_labels}")
            j = in_labels.index(j)
        if not isinstance(j, (int, np.integer)) or not -nu <= int(j) < nu:
            raise ValueError(f"input index {j!r} out of range for {nu} inputs/traces")
        return one(i, int(j) % nu)
    i = out_index(channel)
    return one(i, 0) if nu == 1 else [one(i, j) for j in range(nu)]


def _io_name(labels, i: int, j: int, nu: int) -> str:
    out_labels, in_labels = labels
    return out_labels[i] if nu == 1 else f"{out_labels[i]} <- {in_labels[j]}"


def _grid_info(t, Y, yfinal, yinit, st, rt, labels, channel, yfinal_default=None):
    """Y: (ny, nu, n) responses; yfinal_default: (ny, nu) used where yfinal is None."""
    ny, nu, _ = Y.shape
    yfs = _per_channel(yfinal, (ny, nu), "yfinal")
    y0s = _per_channel(yinit, (ny, nu), "yinit")

    def one(i, j):
        yf = yfs[i, j]
        if yf is None and yfinal_default is not None:
            yf = float(yfinal_default[i, j])
        return _series_info(
            t, Y[i, j], y0s[i, j], yf, st, rt, _io_name(labels, i, j, nu), f"output {labels[0][i]}"
        )

    return _select(one, ny, nu, labels, channel)


def _timeresponse_info(data, channel, yfinal, yinit, st, rt):
    t = _check_time(np.asarray(data.time, dtype=float))
    Y = np.asarray(data.y, dtype=float)
    if Y.ndim == 1:
        Y = Y[None, None, :]
    elif Y.ndim == 2:
        Y = Y[:, None, :]
    if Y.shape[-1] != t.size:
        raise ValueError(f"length mismatch: outputs have {Y.shape[-1]} samples but time has {t.size}")
    ny, nu = Y.shape[:2]
    outs = list(getattr(data, "output_labels", None) or [f"y[{i}]" for i in range(ny)])
    ins = None
    for cand in (getattr(data, "input_labels", None), getattr(data, "trace_labels", None)):
        if cand is not None and len(cand) == nu:
            ins = list(cand)
            break
    ins = ins or [f"trace {j}" for j in range(nu)]
    return _grid_info(t, Y, yfinal, yinit, st, rt, (outs, ins), channel)


def _lti_horizon(sys) -> tuple[np.ndarray, str | None]:
    """Time grid long enough to settle, or (grid, why-not-stable)."""
    poles = np.atleast_1d(np.asarray(sys.poles(), dtype=complex))
    dt = sys.dt
    if dt not in (None, 0):  # discrete time
        step = 1.0 if dt is True else float(dt)
        r = np.abs(poles) if poles.size else np.zeros(1)
        if np.any(r >= 1.0 - 1e-12):
            p = poles[int(np.argmax(r))]
            return np.arange(200) * step, f"unstable system (pole at z = {p:.4g})"
        rmax = float(r.max())
        n = 50 if rmax == 0.0 else int(np.ceil(10.0 / -math.log(rmax))) + 10
        n = int(min(max(n, 50), 100_000))
        return np.arange(n) * step, None
    if poles.size == 0:
        return np.linspace(0.0, 1.0, 101), None
    re = poles.real
    scale = float(np.abs(poles).max())
    if np.any(re >= -1e-10 * max(scale, 1.0)):
        p = poles[int(np.argmax(re))]
        return np.linspace(0.0, 10.0, 1001), f"not asymptotically stable (pole at s = {p:.4g})"
    t_end = 10.0 / float((-re).min())  # slowest mode decayed by e^-10
    dt = 0.05 / scale  # resolve the fastest mode
    wd = float(np.abs(poles.imag).max())
    if wd > 0:
        dt = min(dt, 2 * math.pi / wd / 100.0)  # >= 100 samples per period
    dt = min(dt, t_end / 5000.0)
    n = math.ceil(t_end / dt) + 1
    if n <= 100_001:
        return np.linspace(0.0, t_end, max(n, 2001)), None
    # stiff: a fine uniform section for the fast modes, then a coarse one
    t1 = 20_000 * dt
    return np.concatenate([np.linspace(0.0, t1, 20_001),
                           np.linspace(t1, t_end, 20_001)[1:]]), None


_BLOCK = 256
"""Steps propagated per numpy call in :func:`_step_exact`."""


def _step_exact(sys, t):
    """Exact step responses of a continuous LTI system on a piecewise-uniform grid.

    Zero-order-hold propagation is exact for a constant input, so the
    response is right at every grid point however coarse the step; one
    matrix exponential per uniform section.  The recurrence
    ``x_{k+1} = Phi x_k + Gam`` is propagated :data:`_BLOCK` steps per numpy
    call (``x_{b+i} = Phi^i x_b + (Phi^{i-1} + ... + I) Gam``).  Returns
    ``(ny, nu, len(t))``.
    """
    import control
    from scipy.linalg import expm

    A, B, C, D = (np.asarray(m, dtype=float) for m in control.ssdata(control.ss(sys)))
    n, nu = B.shape
    ny = C.shape[0]
    Y = np.empty((ny, nu, t.size))
    X = np.zeros((n, nu))
    Y[:, :, 0] = C @ X + D
    dts = np.diff(t)
    # uniform sections (linspace's steps differ in their last bits only)
    cuts = np.flatnonzero(np.abs(np.diff(dts)) > 1e-9 * np.maximum(dts[1:], dts[:-1])) + 1
    bounds = np.r_[0, cuts, dts.size]
    k = 1
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        h = float(t[hi] - t[lo]) / (hi - lo)
        end = hi + 1
        M = expm(np.block([[A, B], [np.zeros((nu, n + nu))]]) * h)
        Phi, Gam = M[:n, :n], M[:n, n:]
        L = min(_BLOCK, end - k)
        P = np.empty((L, n, n))
        S = np.empty((L, n, nu))
        P[0], S[0] = Phi, Gam
        for i in range(1, L):
            P[i] = Phi @ P[i - 1]
            S[i] = Phi @ S[i - 1] + Gam
        while k < end:
            m = min(L, end - k)
            Xs = np.einsum("inj,ju->inu", P[:m], X) + S[:m]            # x_{k}..x_{k+m-1}
            Y[:, :, k:k + m] = np.einsum("yn,inu->yui", C, Xs) + D[:, :, None]
            X = Xs[-1]
            k += m
    return Y


def _lti_info(sys, channel, yfinal, yinit, st, rt):
    import control

    ny, nu = sys.noutputs, sys.ninputs
    outs = list(getattr(sys, "output_labels", None) or [f"y[{i}]" for i in range(ny)])
    ins = list(getattr(sys, "input_labels", None) or [f"u[{j}]" for j in range(nu)])
    labels = (outs, ins)
    t, why = _lti_horizon(sys)
    if why is not None:
        return _select(
            lambda i, j: _unstable_info(st, rt, _io_name(labels, i, j, nu), None, why),
            ny, nu, labels, channel,
        )
    yfs = _per_channel(yfinal, (ny, nu), "yfinal")
    y0s = _per_channel(0.0 if yinit is None else yinit, (ny, nu), "yinit")  # MATLAB: 0 for a model
    dc = None
    if any(v is None for v in yfs.flat):
        dc = np.asarray(sys.dcgain(), dtype=float).reshape(ny, nu)
    ref = np.array([[dc[i, j] if yfs[i, j] is None else yfs[i, j] for j in range(nu)]
                    for i in range(ny)], dtype=float)
    band = st * np.abs(ref - y0s.astype(float))
    continuous = sys.dt in (None, 0)
    for _ in range(4):
        if continuous:
            Y = _step_exact(sys, t)
            tt = t
        else:
            resp = control.step_response(sys, T=t, squeeze=False)
            Y = np.asarray(resp.y, dtype=float).reshape(ny, nu, -1)
            tt = np.asarray(resp.time, dtype=float)
        final_err = np.abs(Y[:, :, -1] - ref)
        if np.all((final_err <= 0.25 * band) | (band == 0)):
            break
        # not settled yet: look twice as far (the coarse section doubles its step)
        t = np.concatenate([t, t[-1] + (t[1:] - t[0])]) if t.size < 200_000 else \
            np.linspace(0.0, 2.0 * t[-1], t.size)
    return _grid_info(tt, Y, yfs, y0s, st, rt, labels, channel, dc)


# ---------------------------------------------------------------------------
# stepinfo
# ---------------------------------------------------------------------------


def stepinfo(
    data,
    t=None,
    *,
    yfinal=None,
    yinit=None,
    settling_threshold: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
    channel=None,
    unit=None,
):
    """Rise time, settling time, overshoot and other step-response
    characteristics, with MATLAB ``stepinfo`` semantics.

    Every characteristic is measured relative to the change from `yinit` to
    `yfinal` (see :class:`StepInfo` for the exact definitions), so
    downward steps, offsets (a 3 m -> 4 m climb) and recoveries to zero
    (15 deg -> 0 deg) are measured correctly.  Characteristics that do not
    exist (the response never rises, never settles, the change is zero, the
    run diverged) are NaN and :attr:`StepInfo.reason` says why; no
    exception is raised for them.

    Parameters
    ----------
    data : array_like, TimeResponseData, StateSpace, TransferFunction or SimulationResult
        * 1-D array ``(n,)`` of samples, with `t`.
        * 2-D array ``(n_samples, n_channels)``, with `t`: one
          :class:`StepInfo` per column.
        * python-control ``TimeResponseData`` (from ``step_response``,
          ``forced_response``, ``input_output_response``, ...): its ``time``
          and ``y`` are used; MIMO step responses are indexed
          ``[output][input]``.
        * python-control LTI system (``StateSpace``/``TransferFunction``,
          continuous or discrete): its unit step response from zero state,
          on a grid chosen from its poles (about 10 time constants of the
          slowest pole, at least 100 samples per period of the fastest
          oscillation, extended if the response has not settled; for stiff
          systems a fine section for the fast modes, then a coarse one),
          computed exactly at the grid points (zero-order-hold propagation
          with matrix exponentials, continuous time), with ``yinit = 0`` and
          ``yfinal = dcgain`` as in MATLAB.  A system
          that is not asymptotically stable gives all-NaN characteristics
          with ``unstable=True`` and a reason.
        * quadctl ``SimulationResult`` (duck-typed: ``t``, ``channels``,
          ``result[name]``, ``reference(name)``, ``diverged``,
          ``t_diverged``): ``yfinal`` defaults to the channel's reference at
          the end of the run.  A diverged run (or one with non-finite
          samples) gives all-NaN characteristics, ``unstable=True`` and the
          reason ``"unstable (t = 3.21 s)"``.
    t : array_like, optional
        Sample times, strictly increasing, same length as the samples.
        Required for array data; ignored for the other kinds.
    yfinal : float or array_like, optional
        Final (steady-state) value.  Default: the last sample for data,
        the DC gain for an LTI system, the reference at the end of the run
        for a simulation.  An explicit value (including 0) is always used.
        For several channels: a scalar for all, or one value per channel
        (an array of shape ``(n_channels,)`` or ``(n_outputs, n_inputs)``,
        or a mapping channel name -> value for a simulation).
    yinit : float or array_like, optional
        Initial value (the value before the step).  Default: the first
        sample for data and simulations, 0 for an LTI system (MATLAB's
        default for models).  Note that MATLAB's data syntax defaults to
        ``yinit = 0``; pass ``yinit=0`` for that behaviour.
    settling_threshold : float, optional
        Fraction ``ST`` in (0, 1) of the change (SettlingTime) or of the
        peak error (TransientTime) defining the settling band.  Default 0.02.
    rise_limits : (float, float), optional
        Increasing fractions of the change, in [0, 1], between which the
        rise time is measured.  Default (0.1, 0.9).
    channel : str, int, tuple or sequence, optional
        * SimulationResult: None -> dict of all ``result.channels``; a
          state name (aliases ``roll``, ``pitch``, ``yaw``, ``altitude``
          for ``phi``, ``theta``, ``psi``, ``z``) -> one StepInfo; a list of
          names -> dict.
        * 1-D array: a name to record on the StepInfo.
        * 2-D array: None -> list of StepInfo (one per column); a column
          index -> one StepInfo; a list of ``n_channels`` names -> dict
          name -> StepInfo.
        * LTI system / TimeResponseData: None -> StepInfo for SISO, nested
          list ``S[output][input]`` otherwise; an output index or label ->
          that output (a StepInfo, or a list over inputs); a tuple
          ``(output, input)`` -> one StepInfo.
    unit : str, optional
        Unit of the samples (``"rad"``, ``"m"``, ...), recorded as
        :attr:`StepInfo.unit` and shown by its repr (angles in rad also in
        deg).  Default: the unit of the channel of :mod:`quadctl.channels`
        the signal's name refers to (a simulation's channels, a column or
        output named ``"roll"``/``"phi"``, ...), else none.

    Returns
    -------
    StepInfo or list or dict
        One :class:`StepInfo` per signal, arranged as described under
        `channel`.

    Raises
    ------
    ValueError
        `t` not strictly increasing, length mismatch between the samples and
        `t`, `settling_threshold` not in (0, 1), `rise_limits` not
        increasing or outside [0, 1], NaN/inf in array data (the message
        gives the first index), unknown channel.
    TypeError
        Unsupported `data` type.

    See Also
    --------
    quadctl.tables.compare : tables of these characteristics for several runs.

    Examples
    --------
    A 15 deg -> 0 deg recovery (first order, time constant 0.5 s):

    >>> import numpy as np
    >>> t = np.linspace(0.0, 5.0, 5001)
    >>> y = 15.0 * np.exp(-t / 0.5)
    >>> s = stepinfo(y, t, yfinal=0.0)
    >>> round(s.RiseTime, 3), round(s.SettlingTime, 3)   # 0.5 ln 9, 0.5 ln 50
    (1.099, 1.956)
    >>> s.Overshoot, round(s.SteadyStateError, 4)
    (0.0, -0.0007)

    An LTI system (the example of MATLAB's stepinfo reference page):

    >>> import control
    >>> sys = control.tf([1, 5, 5], [1, 1.65, 5, 6.5, 2])
    >>> s = stepinfo(sys)
    >>> round(s.RiseTime, 2), round(s.SettlingTime, 1), round(s.Overshoot, 1)
    (3.84, 28.0, 7.5)

    (MATLAB's page: RiseTime 3.8456, SettlingTime 27.9762, Overshoot 7.4915,
    on its coarser sample grid.)
    """
    st, rt = _check_options(settling_threshold, rise_limits)
    if unit is not None and not isinstance(unit, str):
        raise TypeError(f"unit must be a str such as 'rad' or 'm', got {unit!r}")
    out = _dispatch(data, t, channel, yfinal, yinit, st, rt)
    return out if unit is None else _with_unit(out, unit)


def _with_unit(out, unit: str):
    """`out` (a StepInfo, or lists/dicts of them) with every StepInfo's unit set."""
    if isinstance(out, StepInfo):
        return dataclasses.replace(out, unit=unit)
    if isinstance(out, dict):
        return {k: _with_unit(v, unit) for k, v in out.items()}
    return [_with_unit(v, unit) for v in out]


def _dispatch(data, t, channel, yfinal, yinit, st, rt):
    if isinstance(data, StepInfo):
        raise TypeError("data is already a StepInfo")
    if isinstance(data, (np.ndarray, list, tuple)) or np.isscalar(data):
        if np.isscalar(data) and not isinstance(data, (int, float, np.number)):
            raise TypeError(f"unsupported data type {type(data).__name__}")
        return _array_info(data, t, channel, yfinal, yinit, st, rt)
    if _is_simresult(data):
        return _simresult_info(data, channel, yfinal, yinit, st, rt)
    mod = type(data).__module__ or ""
    if mod.split(".")[0] == "control":
        import control

        if isinstance(data, control.TimeResponseData):
            return _timeresponse_info(data, channel, yfinal, yinit, st, rt)
        if isinstance(data, (control.StateSpace, control.TransferFunction)):
            return _lti_info(data, channel, yfinal, yinit, st, rt)
        raise TypeError(
            f"unsupported python-control object {type(data).__name__}: simulate it "
            "(e.g. control.input_output_response) and pass the TimeResponseData"
        )
    raise TypeError(
        f"unsupported data type {type(data).__name__}; expected an array of samples, "
        "a python-control TimeResponseData or LTI system, or a quadctl SimulationResult"
    )
