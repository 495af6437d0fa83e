"""The world around the vehicle: wind fields.

:mod:`quadctl.world.wind` holds seeded, bit-reproducible wind fields
(:class:`~quadctl.world.wind.ConstantWind`, the MIL-F-8785C 1-cosine
:class:`~quadctl.world.wind.GustWind`, Dryden turbulence
:class:`~quadctl.world.wind.DrydenWind` and their
:class:`~quadctl.world.wind.SumWind`), each evaluated with numpy or as a
CasADi SX expression of time and a vector of numbers.

Examples
--------
>>> from quadctl.world import ConstantWind
>>> ConstantWind((1.0, 0.0, 0.0))(0.0).tolist()
[1.0, 0.0, 0.0]
"""

from __future__ import annotations

from . import wind
from .wind import (FOOT, LOW_ALTITUDE_CEILING, MIN_REFERENCE_SPEED, ConstantWind, DrydenWind,
                   GustWind, SumWind, WindField, low_altitude_turbulence)

__all__ = ["wind", "WindField", "ConstantWind", "GustWind", "DrydenWind", "SumWind",
           "low_altitude_turbulence", "FOOT", "LOW_ALTITUDE_CEILING", "MIN_REFERENCE_SPEED"]
