"""Airframes: a quadrotor's parameters and its rotor layout, and published presets.

An :class:`Airframe` is what a :class:`~quadctl.model.QuadrotorModel` is built
for: the numbers (:class:`~quadctl.params.QuadrotorParams`: mass, the full
inertia tensor, the rotor coefficients and limits, the motor's time
constant, the aerodynamic coefficients) and the structure
(:class:`~quadctl.airframes.RotorLayout`: where the rotors are, which way
they spin, their individual coefficients).

Presets (:meth:`Airframe.preset`), with their sources in ``docs/user_guide/airframes.rst``:

``"thesis"``
    Table 3.1 of the thesis (650 g, "+" frame), with the Kmot reading of
    :class:`~quadctl.params.QuadrotorParams` and a rotor-speed limit for a
    thrust-to-weight ratio of 2 (the thesis states none).
``"crazyflie"``
    A Bitcraze Crazyflie 2.x (27 g, "x" frame): mass and the full inertia
    tensor (with its products of inertia) identified by Förster (2015),
    the thrust coefficient and speed limit from Bitcraze's thrust
    measurements, Förster's torque-to-thrust ratio, RotorPy's motor time
    constant and rotor-drag coefficients.
``"hummingbird"``
    An AscTec Hummingbird (500 g, "x" frame) with the parameters of
    RotorPy 3.0 (Folk et al. 2023), aerodynamic coefficients included.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..params import QuadrotorParams
from .geometry import RotorLayout

__all__ = ["Airframe", "PRESETS"]


def _thesis() -> tuple:
    # QuadrotorParams()'s omega_max: thrust-to-weight 2 (four rotors at omega_max
    # lift twice the weight)
    return (QuadrotorParams(), RotorLayout.plus(),
            "Sayed (2019), Table 3.1; omega_max for a thrust-to-weight ratio of 2 (quadctl's "
            "assumption; the thesis states no limit)")


def _crazyflie() -> tuple:
    kf = 2.3e-8                        # N s^2: 14.5 g of thrust at 2500 rad/s (Bitcraze)
    p = QuadrotorParams(
        mass=0.027, Ixx=1.657171e-5, Iyy=1.6655602e-5, Izz=2.9261652e-5,
        Ixy=0.830806e-6, Ixz=0.718277e-6, Iyz=1.800197e-6,       # Förster (2015)
        arm_length=0.046,              # 92 mm motor-to-motor diagonal (Bitcraze)
        Jr=0.0,                        # not identified; negligible at this size
        Kf=kf, Km=0.005964552 * kf,    # Förster's torque-to-thrust ratio [m]
        Kr_motor=0.005964552 * kf, omega_min=0.0, omega_max=2500.0,
        tau_m=0.072,                   # RotorPy 3.0's value (from Eschmann et al. 2024)
        k_d=10.2506e-7, k_z=7.553e-7)  # RotorPy 3.0's rotor drag (from Förster 2015)
    return (p, RotorLayout.cross(),
            "Förster (2015) mass, inertia tensor and torque-to-thrust ratio; Bitcraze thrust "
            "and speed measurements; RotorPy 3.0 (Folk et al. 2023) motor time constant and "
            "rotor drag")


def _hummingbird() -> tuple:
    p = QuadrotorParams(
        mass=0.500, Ixx=3.65e-3, Iyy=3.68e-3, Izz=7.03e-3, arm_length=0.17, Jr=0.0,
        Kf=5.57e-6, Km=1.36e-7, Kr_motor=1.36e-7, omega_min=0.0, omega_max=1500.0,
        tau_m=0.005, cd_x=0.5e-2, cd_y=0.5e-2, cd_z=1e-2, k_d=1.19e-4, k_z=2.32e-4,
        k_h=3.39e-3)
    return (p, RotorLayout.cross(), "RotorPy 3.0 (Folk et al. 2023), hummingbird_params")


PRESETS = {"thesis": _thesis, "crazyflie": _crazyflie, "hummingbird": _hummingbird}
"""Preset name -> builder of ``(params, layout, source)``."""


@dataclass(frozen=True)
class Airframe:
    """A quadrotor airframe: its parameters and its rotor layout.

    Parameters
    ----------
    params : QuadrotorParams
        The numbers (mass, inertia tensor, coefficients, limits, motor and
        aerodynamic constants).
    layout : RotorLayout or {"+", "x"}
        The rotor geometry (positions in units of ``params.arm_length``).
    name : str
        A label.
    source : str
        Where the numbers come from.

    Examples
    --------
    >>> cf = Airframe.preset("crazyflie")
    >>> cf.layout.name, round(cf.params.thrust_to_weight, 2)
    ('x', 2.17)
    >>> round(Airframe.preset("thesis").params.thrust_to_weight, 6)
    2.0
    """

    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    layout: RotorLayout = field(default_factory=RotorLayout.plus)
    name: str = "custom"
    source: str = ""

    def __post_init__(self):
        if not isinstance(self.params, QuadrotorParams):
            raise TypeError(f"Airframe.params must be a QuadrotorParams, got "
                            f"{type(self.params).__name__}")
        object.__setattr__(self, "layout", RotorLayout.of(self.layout))
        for f in ("name", "source"):
            if not isinstance(getattr(self, f), str):
                raise TypeError(f"Airframe.{f} must be a str, got {getattr(self, f)!r}")

    @classmethod
    def preset(cls, name: str, **changes) -> "Airframe":
        """A published airframe (``"thesis"``, ``"crazyflie"``, ``"hummingbird"``).

        Parameters
        ----------
        name : str
            The preset (see :data:`PRESETS`).
        **changes
            :class:`~quadctl.params.QuadrotorParams` fields to override
            (e.g. ``omega_max=math.inf`` for ideal rotors).

        Returns
        -------
        Airframe

        Examples
        --------
        >>> Airframe.preset("hummingbird", mass=0.55).params.mass
        0.55
        """
        if name not in PRESETS:
            raise ValueError(f"Airframe.preset: unknown airframe {name!r}; presets are "
                             f"{sorted(PRESETS)}")
        p, lay, src = PRESETS[name]()
        return cls(p.replace(**changes) if changes else p, lay, name, src)

    @classmethod
    def from_rotors(cls, positions, spins, *, kf, km, name: str = "custom", **params):
        """An airframe from per-rotor data in metres.

        Parameters
        ----------
        positions : array_like, shape (4, 2)
            Rotor hub positions (x forward, y left) [m] relative to the
            centre of mass.
        spins : sequence of 4 of {+1, -1}
            +1 counter-clockwise seen from above, -1 clockwise.
        kf, km : float or sequence of 4 floats
            Thrust [N s^2] and drag-moment [N m s^2] coefficient of each rotor.
        name : str
        **params
            Other :class:`~quadctl.params.QuadrotorParams` fields (mass,
            inertia, limits...).

        Returns
        -------
        Airframe
            ``arm_length`` is the mean hub distance, ``Kf`` and ``Km`` the
            mean coefficients, the layout holds the rest.

        Examples
        --------
        >>> a = Airframe.from_rotors([[0.1, 0.1], [0.1, -0.1], [-0.1, -0.1], [-0.1, 0.1]],
        ...                          [-1, 1, -1, 1], kf=[1e-5, 1e-5, 1.1e-5, 1e-5], km=2e-7)
        >>> round(a.params.arm_length, 4), round(a.layout.thrust_factors[2], 4)
        (0.1414, 1.0732)
        """
        P = np.asarray(positions, dtype=float)
        if P.shape != (4, 2) or not np.all(np.isfinite(P)):
            raise ValueError(f"positions must be a finite array of shape (4, 2) [m], got "
                             f"shape {np.shape(positions)}")
        kfv = np.broadcast_to(np.asarray(kf, dtype=float), (4,))
        kmv = np.broadcast_to(np.asarray(km, dtype=float), (4,))
        for nm, v in (("kf", kfv), ("km", kmv)):
            if not np.all(np.isfinite(v) & (v > 0)):
                raise ValueError(f"{nm} must be positive and finite, got {v.tolist()}")
        arm = float(np.mean(np.hypot(P[:, 0], P[:, 1])))
        if not arm > 0:
            raise ValueError("positions: the rotors are all at the centre of mass")
        Kf, Km = float(kfv.mean()), float(kmv.mean())
        lay = RotorLayout(positions=tuple(map(tuple, P / arm)), spins=tuple(spins),
                          thrust_factors=tuple(kfv / Kf), moment_factors=tuple(kmv / Km),
                          name=name)
        p = QuadrotorParams(**{"arm_length": arm, "Kf": Kf, "Km": Km, **params})
        return cls(p, lay, name, "")

    def replace(self, **changes) -> "Airframe":
        """A copy with parameters (``mass=...``) or fields (``layout=...``) changed.

        Parameters
        ----------
        **changes
            :class:`~quadctl.params.QuadrotorParams` fields, or ``params``,
            ``layout``, ``name``, ``source``.

        Returns
        -------
        Airframe

        Examples
        --------
        >>> Airframe.preset("thesis").replace(mass=0.6).params.mass
        0.6
        """
        own = {k: changes.pop(k) for k in ("params", "layout", "name", "source") if k in changes}
        out = dataclasses.replace(self, **own)
        if changes:
            out = dataclasses.replace(out, params=out.params.replace(**changes))
        return out

    def describe(self) -> str:
        """The airframe as Markdown: its name, source, layout and every parameter."""
        lines = [f"**{self.name}** ({self.layout.name} frame, thrust-to-weight "
                 f"{self.params.thrust_to_weight:.3g})", "", f"source: {self.source or 'user'}",
                 "", self.params.describe()]
        return "\n".join(lines)

    def __repr__(self):
        p = self.params
        return (f"Airframe({self.name!r}, {self.layout.name} frame, mass={p.mass:g} kg, "
                f"arm={p.arm_length:g} m, thrust/weight={p.thrust_to_weight:.3g}, "
                f"tau_m={p.tau_m:g} s)")
