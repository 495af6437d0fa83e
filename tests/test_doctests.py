"""Run the docstring examples of every quadctl module as doctests.

One test per module of the package (``quadctl`` itself and everything
``pkgutil.walk_packages`` finds under it).  Each runs ``doctest`` with
``ELLIPSIS | NORMALIZE_WHITESPACE`` on the module's own docstrings (names a
module imports from elsewhere are tested where they are defined) and fails
on any failing example, with doctest's report as the message.  Matplotlib is
switched to the non-interactive Agg backend first, so plotting examples run
headless.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

import quadctl  # noqa: E402

OPTIONFLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

MODULES = ["quadctl"] + sorted(
    m.name for m in pkgutil.walk_packages(quadctl.__path__, "quadctl."))
SLOW = {"quadctl.loop"}  # examples that take more than ten seconds (loop reports)


@pytest.mark.parametrize("module_name", [pytest.param(m, marks=pytest.mark.slow) if m in SLOW
                                         else m for m in MODULES])
def test_module_doctests(module_name):
    import matplotlib.pyplot as plt

    module = importlib.import_module(module_name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=OPTIONFLAGS)
    report = []
    try:
        for test in finder.find(module, module_name):
            runner.run(test, out=report.append)
    finally:
        plt.close("all")
    result = runner.summarize(verbose=False)
    assert result.failed == 0, (
        f"{result.failed} of {result.attempted} doctest examples failed in {module_name}:\n"
        + "".join(report))
