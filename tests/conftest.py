"""Test tiers and the session's shared objects.

Tiers (markers registered in pyproject.toml):

* ``slow``: expensive numerics (a live solve_ivp comparison, a full-budget tuning);
* ``e2e``: end to end, as a reader or user runs it: a subprocess (gallery
  examples, the guides' scripts, the command line as a process, a browser)
  or a guide page's shown session;
* ``study``: runs the chapter-5 study (or reads it: the analysis scripts) or
  the readings ranking.

``python -m pytest -q`` runs the default tier: every test without one of those
markers (the others are deselected, and the summary line counts them).
``--full`` runs everything; an explicit ``-m EXPR`` replaces the default
selection (``-m "slow or e2e or study"`` runs just the extra tiers).  A test
named on the command line by its node id (``file.py::test``) runs whatever its
tier.
"""

import os
import tempfile

import matplotlib
import pytest

matplotlib.use("Agg")

# compiled closed loops go to one cache shared by the session (and by the
# subprocesses it starts) unless the user set one
os.environ.setdefault("QUADCTL_CACHE", os.path.join(tempfile.gettempdir(), "quadctl-test-cache"))

EXTRA_TIERS = ("slow", "e2e", "study")
"""Markers of the tests the default run deselects."""


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true", default=False,
                     help="run every tier: also the tests marked " + ", ".join(EXTRA_TIERS)
                          + " (deselected by default)")


def _named(config):
    """Node ids given on the command line (``path::name``), as pytest spells them."""
    out = set()
    for arg in config.args:
        path, sep, rest = arg.partition("::")
        if not sep:
            continue
        try:
            rel = (config.invocation_params.dir / path).resolve().relative_to(config.rootpath)
        except ValueError:
            continue
        out.add(f"{rel.as_posix()}::{rest}")
    return out


@pytest.hookimpl(tryfirst=True)  # before -m reads the markers
def pytest_collection_modifyitems(config, items):
    for item in items:
        names = getattr(item, "fixturenames", ())
        if "quick_study" in names:
            item.add_marker(pytest.mark.study)  # the study tier: see quick_study
        # under -n, the tests that share a study (or the readings memo it fills) go to
        # one worker, so it runs once
        if "quick_study" in names or "ranked_readings" in names:
            item.add_marker(pytest.mark.xdist_group("quick_study"))
        elif "tiny_study" in names:
            item.add_marker(pytest.mark.xdist_group("tiny_study"))
    if config.getoption("--full") or config.getoption("markexpr"):
        return
    named = _named(config)
    keep, extra = [], []
    for item in items:
        tiered = any(item.get_closest_marker(m) for m in EXTRA_TIERS)
        chosen = item.nodeid in named or item.nodeid.split("[", 1)[0] in named
        (extra if tiered and not chosen else keep).append(item)
    if extra:
        config.hook.pytest_deselected(items=extra)
        items[:] = keep
        config._quadctl_deselected = len(extra)
        if hasattr(config, "workeroutput"):  # a pytest-xdist worker: tell the controller
            config.workeroutput["quadctl_deselected"] = len(extra)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """Under pytest-xdist the workers collect and deselect; the controller's summary line
    counts what they deselected (every worker collects the same tests)."""
    n = getattr(node, "workeroutput", {}).get("quadctl_deselected")
    if n:
        node.config._quadctl_deselected = n


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    n = getattr(config, "_quadctl_deselected", 0)
    if n:
        terminalreporter.write_line(
            f"default tier: {n} tests marked {'/'.join(EXTRA_TIERS)} deselected "
            f"(run them with --full, or -m \"{' or '.join(EXTRA_TIERS)}\")")


# -- closed loops built once per session ------------------------------------------
@pytest.fixture(autouse=True)
def _closed_loops_outlive_clear_cache():
    """A test that calls ``quadctl.simulation.clear_cache()`` (to watch a fresh build, a
    fallback to the VM, or a doctest of it) leaves the session's closed loops as they
    were before it, instead of making every later test build its loops again.  Loops
    built by a test that did not clear the cache stay for the tests after it."""
    from quadctl.simulation import closedloop

    caches = [getattr(closedloop, name, None) for name in ("_CACHE", "_FIELDS")]
    caches = [c for c in caches if isinstance(c, dict)]
    before = [dict(c) for c in caches]
    yield
    for cache, kept in zip(caches, before):
        if any(k not in cache for k in kept):   # cleared: back to the state before the test
            cache.clear()
            cache.update(kept)


# -- the quick study, once per session ------------------------------------------------
@pytest.fixture(scope="session")
def ranked_readings():
    """``rank(law, quick=False)``: :func:`quadctl.thesis.readings.rank_readings`, each
    ranking computed once per session (the quick study's sections rank the same
    readings, and :func:`quick_study` hands them this function)."""
    from quadctl.thesis import readings

    memo = {}

    def rank(law, *, quick=False, **options):
        # the other options (progress, workers) only show or spread the work: the
        # ranking is the same for any of them, so it is remembered by (law, quick)
        if (law, quick) not in memo:
            memo[law, quick] = readings.rank_readings(law, quick=quick, **options)
        return memo[law, quick]

    return rank


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory, ranked_readings):
    """The chapter-5 study at its quick budget, run once per session in this process:
    :func:`quadctl.thesis.reproduce` (``quadctl reproduce --quick``), its report folder
    in a temporary directory (``quick_study.out``).  A test that uses it is in the
    ``study`` tier."""
    import warnings

    from quadctl.thesis import report, study

    out = tmp_path_factory.mktemp("reproduction")
    mp = pytest.MonkeyPatch()
    if hasattr(study, "rank_readings"):  # the sections rank through the session's memo
        mp.setattr(study, "rank_readings", ranked_readings)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # tunings' warnings (gains on bounds): not tested here
            result = report.reproduce(out, quick=True, progress=False)
    finally:
        mp.undo()
    assert result.complete, (result.errors, result.interrupted)
    return result


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory):
    """The chapter-5 study end to end at a smoke budget, for the default tier: the same
    :func:`quadctl.thesis.reproduce`, every section and the report, with the reading
    studies cut to the three readings the study always scores (the law as printed, the
    reproduction's, quadctl's variant), swarms of 4 x 2 (PID) and 4 x 1 (SMC,
    backstepping), the beyond section's samples and grid cut to 4 plants, tilts
    0 and 60 deg and one 2 x 1 robust tuning, its laws to the thesis's three, and the
    digital loop's to 250 Hz,
    ideal sensing and 2 s (tests/test_sensors.py flies the estimators), the embedded
    table's NMPC to 3 samples.  What is checked on it holds at any
    budget (the tables are views of the records, the claims read the tables'
    numbers); the quick study (:func:`quick_study`) checks the same at the quick one.
    The tests that read it are in the ``xdist_group`` ``"tiny_study"``: under
    ``pytest -n`` one worker runs them all, and the study once."""
    import warnings

    from quadctl import NMPC
    from quadctl.thesis import beyond, digital, readings, report, study
    from quadctl.thesis.scenarios import NMPC_RATE

    def rank(law, *, quick=False, progress=None, workers=None):
        kept = list(dict.fromkeys((readings.AS_PRINTED[law], readings.REPRODUCTION[law],
                                   readings.QUADCTL_VARIANTS[law])))
        scores = readings._score_all(kept, law, None)
        return tuple(sorted(scores, key=lambda s: s.distance))

    class Tiny(study.StudyConfig):
        @classmethod
        def make(cls, quick=False, seed=2019, jobs=None):
            return study.StudyConfig(True, seed, jobs, (4, 2), (4, 1))

    out = tmp_path_factory.mktemp("tiny-reproduction")
    mp = pytest.MonkeyPatch()
    mp.setattr(study, "rank_readings", rank)
    mp.setattr(report, "StudyConfig", Tiny)
    mp.setitem(beyond.BUDGETS, "quick", beyond.BeyondBudget(4, (0.0, 60.0), 1, (2, 1)))
    # the thesis's three laws (each law adds its compiled loops; the quick study of the
    # study tier flies the section's others, tests/test_adaptive.py and
    # tests/test_geometric.py their campaigns)
    mp.setattr(beyond, "LAWS", ("PID", "Sliding mode", "Backstepping"))
    mp.setitem(digital.BUDGETS, "quick", digital.DigitalBudget((250,), 2.0, ("ideal",)))
    # the embedded table's NMPC row at a horizon of 3 (its C builds in seconds; the
    # section's own, 10 samples, is timed in tests/test_nmpc_everywhere.py's slow tier)
    mp.setattr(study, "study_nmpc", lambda: NMPC(horizon=3, rate=NMPC_RATE))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # tunings' warnings (gains on bounds): not tested here
            result = report.reproduce(out, quick=True, jobs=1, progress=False)
    finally:
        mp.undo()
    assert result.complete, (result.errors, result.interrupted)
    return result
