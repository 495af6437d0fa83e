"""Deprecated: use :mod:`quadctl.stepresponse` and :mod:`quadctl.tables`.

``stepinfo`` and ``StepInfo`` now live in :mod:`quadctl.stepresponse`,
``Table`` and ``compare`` in :mod:`quadctl.tables` (all four are also
``quadctl.stepinfo``, ``quadctl.StepInfo``, ``quadctl.Table`` and
``quadctl.compare``).  This module re-exports them for one release and
warns when imported.
"""

import warnings

from .stepresponse import StepInfo, stepinfo
from .tables import Table, compare

__all__ = ["stepinfo", "StepInfo", "compare", "Table"]

warnings.warn(
    "quadctl.metrics is deprecated and will be removed in the next release: import stepinfo "
    "and StepInfo from quadctl.stepresponse, Table and compare from quadctl.tables "
    "(or all four from quadctl)",
    DeprecationWarning,
    stacklevel=2,
)
