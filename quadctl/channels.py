"""The one table of channels: what every module of quadctl means by "roll".

A *channel* is a controlled quantity: roll, pitch, yaw, altitude and the
horizontal positions x and y.  Each has a name (``"roll"``), the plant state
that measures it (``"phi"``, entry 0 of the state vector of eq 3.25) and its
rate (``"dphi"``), the wrench input that drives it most directly (``U2``), a
unit, a display title and the aliases a user may type.  Aliases are resolved
in one direction only, alias -> :class:`Channel`; :func:`channel` is the one
place where this happens, and every other module asks it.

Position channels x and y have no input of their own (a quadrotor moves
sideways by tilting); their ``input`` is the one that tilts it that way
(``x`` through pitch, ``U3``; ``y`` through roll, ``U2``), as in the
linearized transfer functions of :func:`quadctl.channel_tf`.

To add a channel, add one :class:`Channel` row to :data:`CHANNELS`.

Examples
--------
>>> from quadctl.channels import channel, state_name
>>> ch = channel("roll")
>>> ch.state, ch.index, ch.input, ch.unit
('phi', 0, 'U2', 'rad')
>>> channel("theta").name, state_name("altitude")
('pitch', 'z')
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "Channel", "CHANNELS", "ATTITUDE_ALTITUDE", "ANGLE_CHANNELS", "POSITION_CHANNELS",
    "channel", "channels", "state_name", "channel_names", "state_names", "aliases",
]


@dataclass(frozen=True)
class Channel:
    """One controlled quantity and everything the library knows of it.

    Attributes
    ----------
    name : str
        Channel name, e.g. ``"roll"`` (gain fields are ``f"{name}_kp"``).
    state : str
        The state that measures it (eq 3.25), e.g. ``"phi"``; also the
        key of the channel in references, results and step metrics.
    index : int
        Position of :attr:`state` in the rigid-body state vector.
    rate : str
        The state holding its time derivative, e.g. ``"dphi"``.
    rate_index : int
        Position of :attr:`rate` in the state vector.
    input : str
        The wrench input that drives it (``U1..U4``, eq 3.26).
    input_index : int
        Position of :attr:`input` in ``U``.
    unit : str
        SI unit of the state (``"rad"`` or ``"m"``).
    display_unit : str
        Unit in which tables and figures show it (``"deg"`` or ``"m"``).
    scale : float
        Factor from :attr:`unit` to :attr:`display_unit`.
    title : str
        Title for figures and tables, e.g. ``"Roll angle φ"``.
    symbol : str
        LaTeX symbol of the state, e.g. ``r"\\phi"``.
    aliases : tuple of str
        Other names accepted for the channel (besides :attr:`name` and
        :attr:`state`).
    """

    name: str
    state: str
    index: int
    rate: str
    rate_index: int
    input: str
    input_index: int
    unit: str
    display_unit: str
    scale: float
    title: str
    symbol: str
    aliases: tuple[str, ...] = ()

    @property
    def is_angle(self) -> bool:
        """Whether the channel is an angle (shown in degrees)."""
        return self.unit == "rad"

    @property
    def names(self) -> tuple[str, ...]:
        """Every name that resolves to this channel."""
        return (self.name, self.state) + self.aliases


_DEG = 180.0 / math.pi

CHANNELS: tuple[Channel, ...] = (
    Channel("roll", "phi", 0, "dphi", 1, "U2", 1, "rad", "deg", _DEG, "Roll angle φ", r"\phi"),
    Channel("pitch", "theta", 2, "dtheta", 3, "U3", 2, "rad", "deg", _DEG, "Pitch angle θ",
            r"\theta"),
    Channel("yaw", "psi", 4, "dpsi", 5, "U4", 3, "rad", "deg", _DEG, "Yaw angle ψ", r"\psi",
            ("heading",)),
    Channel("altitude", "z", 6, "dz", 7, "U1", 0, "m", "m", 1.0, "Altitude z", "z",
            ("height",)),
    Channel("x", "x", 8, "dx", 9, "U3", 2, "m", "m", 1.0, "Position x", "x"),
    Channel("y", "y", 10, "dy", 11, "U2", 1, "m", "m", 1.0, "Position y", "y"),
)
"""Every channel, in the order of the reference matrix the laws see."""

_BY_NAME: dict[str, Channel] = {}
for _c in CHANNELS:
    for _n in _c.names:
        if _BY_NAME.setdefault(_n, _c) is not _c:  # pragma: no cover - table consistency
            raise RuntimeError(f"channel name {_n!r} is used twice")
del _c, _n

ATTITUDE_ALTITUDE: tuple[str, ...] = tuple(c.name for c in CHANNELS[:4])
"""The thesis's four controlled channels: roll, pitch, yaw, altitude."""

ANGLE_CHANNELS: tuple[str, ...] = tuple(c.name for c in CHANNELS if c.is_angle)
"""Roll, pitch, yaw."""

POSITION_CHANNELS: tuple[str, ...] = tuple(c.name for c in CHANNELS if c.state in ("x", "y", "z"))
"""Altitude, x, y (the translational channels)."""


def channel(name) -> Channel:
    """The :class:`Channel` a name refers to (its name, state or an alias).

    Parameters
    ----------
    name : str or Channel
        ``"roll"``, ``"phi"``, ``"altitude"``, ``"z"``, ... (a
        :class:`Channel` is returned as it is).

    Returns
    -------
    Channel

    Raises
    ------
    ValueError
        For an unknown name; the message lists the known ones.
    TypeError
        For a name that is not a string.

    Examples
    --------
    >>> channel("z").name
    'altitude'
    """
    if isinstance(name, Channel):
        return name
    if not isinstance(name, str):
        raise TypeError(f"a channel name must be a str, got {type(name).__name__} {name!r}")
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown channel {name!r}; expected one of {list(aliases())}") from None


def channels(names=None, *, allowed=None) -> tuple[Channel, ...]:
    """Resolve a channel name or a sequence of them, refusing repeats.

    Parameters
    ----------
    names : str or sequence of str, optional
        Default: the four channels of the thesis (:data:`ATTITUDE_ALTITUDE`).
    allowed : sequence of str, optional
        Channel names that may be asked for; others raise ``ValueError``.

    Returns
    -------
    tuple of Channel

    Examples
    --------
    >>> [c.state for c in channels(["roll", "altitude"])]
    ['phi', 'z']
    """
    if names is None:
        names = ATTITUDE_ALTITUDE
    if isinstance(names, (str, Channel)):
        names = (names,)
    try:
        names = list(names)
    except TypeError:
        raise TypeError(f"channels must be a channel name or a sequence of them, "
                        f"got {names!r}") from None
    out = []
    for n in names:
        c = channel(n)
        if allowed is not None and c.name not in allowed:
            raise ValueError(f"channel {n!r} is not available here; choose from {list(allowed)}")
        if c in out:
            raise ValueError(f"channel {n!r} given twice")
        out.append(c)
    return tuple(out)


def state_name(name) -> str:
    """The state name of a channel (``"roll"`` -> ``"phi"``, ``"phi"`` -> ``"phi"``).

    Examples
    --------
    >>> state_name("pitch")
    'theta'
    """
    return channel(name).state


def channel_names(names=None) -> tuple[str, ...]:
    """Channel names (``"roll"``...) of a sequence of names.

    Examples
    --------
    >>> channel_names(["phi", "z"])
    ('roll', 'altitude')
    """
    return tuple(c.name for c in channels(names))


def state_names(names=None) -> tuple[str, ...]:
    """State names (``"phi"``...) of a sequence of channel names.

    Examples
    --------
    >>> state_names()
    ('phi', 'theta', 'psi', 'z')
    """
    return tuple(c.state for c in channels(names))


def aliases() -> tuple[str, ...]:
    """Every accepted channel name, canonical names first.

    Examples
    --------
    >>> aliases()[:4]
    ('roll', 'pitch', 'yaw', 'altitude')
    """
    names = [c.name for c in CHANNELS]
    return tuple(names + [n for n in _BY_NAME if n not in names])
