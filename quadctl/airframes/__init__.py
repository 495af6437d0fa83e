"""Airframes of any quadrotor geometry: rotor layouts and published presets.

:class:`RotorLayout` is the structure (rotor positions, spin directions,
per-rotor coefficients; the mixer and its inverse follow from it),
:class:`Airframe` pairs a layout with its :class:`~quadctl.params.QuadrotorParams`,
and :meth:`Airframe.preset` gives the thesis's Table 3.1 airframe, a
Crazyflie 2.x and an AscTec Hummingbird.
"""

from .geometry import RotorLayout
from .presets import PRESETS, Airframe

__all__ = ["RotorLayout", "Airframe", "PRESETS"]
