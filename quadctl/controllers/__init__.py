"""Controllers: the symbolic-law contract, the derived-law base and the thesis's laws.

One law per module: :mod:`~quadctl.controllers.base` (the contract),
:mod:`~quadctl.controllers.derived` (the toolkit of laws derived from the
model), :mod:`~quadctl.controllers.pid`, :mod:`~quadctl.controllers.smc`,
:mod:`~quadctl.controllers.backstepping`, :mod:`~quadctl.controllers.adaptive`
(adaptive backstepping, integral sliding mode), :mod:`~quadctl.controllers.linear`
(state feedback and python-control LTI laws),
:mod:`~quadctl.controllers.position` (an outer position loop around any law),
:mod:`~quadctl.controllers.geometric` (geometric tracking control on SE(3)) and
:mod:`~quadctl.controllers.mpc` (nonlinear model predictive control, real-time iteration).
"""

from .base import Controller, ControlLaw, Gains, REF_CHANNELS, RefView, gain, channel_gains
from .derived import DerivedLaw, LyapunovTrace
from .linear import LinearController, StateFeedback, NoGains
from .pid import PID, PIDGains, PID_PRESETS
from .smc import SlidingMode, SMCGains, SMC_PRESETS
from .backstepping import Backstepping, BacksteppingGains, BACKSTEPPING_PRESETS
from .adaptive import (AdaptiveBackstepping, AdaptiveBacksteppingGains, IntegralSlidingMode,
                       IntegralSMCGains)
from .position import PositionController, PositionGains
from .geometric import Geometric, GeometricGains
from .mpc import NMPC, NMPCWeights, MPCSolution

__all__ = ["Controller", "ControlLaw", "Gains", "REF_CHANNELS", "RefView", "gain",
           "channel_gains", "DerivedLaw", "LyapunovTrace", "LinearController", "StateFeedback",
           "NoGains",
           "PID", "PIDGains", "PID_PRESETS", "SlidingMode", "SMCGains", "SMC_PRESETS",
           "Backstepping", "BacksteppingGains", "BACKSTEPPING_PRESETS",
           "AdaptiveBackstepping", "AdaptiveBacksteppingGains", "IntegralSlidingMode",
           "IntegralSMCGains", "PositionController", "PositionGains", "Geometric",
           "GeometricGains", "NMPC", "NMPCWeights", "MPCSolution"]
