"""Deprecated: the chapter-5 study moved to :mod:`quadctl.thesis.study` (the
sections, returning data) and :mod:`quadctl.thesis.report` (the rendering and
:func:`reproduce`).  This module re-exports the old names for one release.
"""

from __future__ import annotations

import warnings

from .report import Study, reproduce
from .study import OVERSHOOT_FREE, PID_SPACE, StudyConfig, distance

__all__ = ["reproduce", "Study", "StudyConfig", "distance", "PID_SPACE", "OVERSHOOT_FREE"]

warnings.warn("quadctl.thesis.runner is deprecated: use quadctl.thesis (reproduce, Study, "
              "StudyConfig, distance), quadctl.thesis.study (the sections) or "
              "quadctl.thesis.report (the rendering)", DeprecationWarning, stacklevel=2)
