"""The guide's snippets print what the pages show.

The ``.. code-block:: pycon`` blocks of ``docs/getting_started.rst``,
``docs/reproduction.rst`` and ``docs/user_guide/*.rst`` are doctests: each page runs, its blocks in order,
in one namespace, and every output must match the one shown, with
``ELLIPSIS | NORMALIZE_WHITESPACE`` and a float tolerance (a number shown
with ``d`` decimals matches any within one unit of its last decimal, the
rule of pytest's ``NUMBER`` option; magnitudes below 1e-9 match each other,
so round-off noise need not be reproduced digit for digit).

(``tests/test_examples.py`` runs the pages' plain ``.. code-block:: python``
blocks as scripts.)
"""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted([ROOT / "docs" / "getting_started.rst", ROOT / "docs" / "reproduction.rst",
                *(ROOT / "docs" / "user_guide").glob("*.rst")])
PAGES = [p for p in PAGES if ".. code-block:: pycon" in p.read_text("utf-8")]
OPTIONFLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE

_NUMBER = re.compile(r"(?<![\w.])([-+]?(?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?\d+[eE][-+]?\d+)"
                     r"(?![\w.])")
_TINY = 1e-9


def _tolerance(text: str) -> float:
    mantissa, _, exponent = text.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 10.0 ** (-decimals + (int(exponent) if exponent else 0))


class FloatChecker(doctest.OutputChecker):
    """``doctest.OutputChecker`` that accepts floats equal to the precision shown.

    The shown output becomes a pattern: its text literally (any run of
    whitespace matching any other), ``...`` matching anything, and each
    number a slot whose value must be within the tolerance above.
    """

    def check_output(self, want, got, optionflags):
        if super().check_output(want, got, optionflags):
            return True
        want = re.sub(r"(?m)^<BLANKLINE>\s*?$", "", want)
        if not _NUMBER.search(want):
            return False
        parts, numbers = [], []
        pos = 0
        for m in _NUMBER.finditer(want):
            parts.append(_literal(want[pos:m.start(1)]))
            parts.append(r"([-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?|nan|inf)")
            numbers.append(m.group(1))
            pos = m.end(1)
        parts.append(_literal(want[pos:]))
        match = re.fullmatch("".join(parts), got.strip(), flags=re.DOTALL)
        if match is None:
            return False
        for w, g in zip(numbers, match.groups()):
            wv, gv = float(w), float(g)
            if not (abs(wv - gv) <= _tolerance(w) * (1 + 1e-9)
                    or (abs(wv) < _TINY and abs(gv) < _TINY)):
                return False
        return True


def _literal(text: str) -> str:
    """Regex of a piece of shown output: whitespace-insensitive, ``...`` a wildcard."""
    pieces = []
    for i, chunk in enumerate(text.split("...")):
        if i:
            pieces.append(".*?")
        words = chunk.split()
        lead = r"\s*" if chunk[:1].isspace() or not chunk else ""
        tail = r"\s*" if chunk[-1:].isspace() else ""
        pieces.append(lead + r"\s+".join(re.escape(w) for w in words) + (tail if words else ""))
    return "".join(pieces)


def test_float_checker():
    c = FloatChecker()
    assert c.check_output("cost 0.0667, 1.53 s\n", "cost 0.066706, 1.5341 s\n", OPTIONFLAGS)
    assert not c.check_output("cost 0.0667\n", "cost 0.0689\n", OPTIONFLAGS)
    assert c.check_output("[1.2e-05  3.0]\n", "[1.21e-05 3.04]\n", OPTIONFLAGS)
    assert c.check_output("error 2.2e-16\n", "error -4.4e-17\n", OPTIONFLAGS)
    assert not c.check_output("3 runs\n", "4 runs\n", OPTIONFLAGS)
    assert c.check_output("cost 0.0561 in ... s (done)\n", "cost 0.056134 in 0.96 s (done)\n",
                          OPTIONFLAGS)
    assert not c.check_output("cost 0.0561 in ... s\n", "cost 0.0571 in 0.96 s\n", OPTIONFLAGS)
    assert c.check_output("| a |  1.5 |\n<BLANKLINE>\nnote\n", "| a | 1.52 |\n\nnote\n",
                          OPTIONFLAGS)


def test_every_guide_page_shows_outputs():
    names = {p.name for p in PAGES}
    assert {"getting_started.rst", "model.rst", "controllers.rst", "own_law.rst",
            "simulation.rst", "metrics.rst", "loop_analysis.rst", "tuning.rst",
            "reproduction.rst"} <= names, names
    for page in PAGES:
        test = doctest.DocTestParser().get_doctest(page.read_text("utf-8"), {}, page.name,
                                                   str(page), 0)
        prints = [e for e in test.examples if "print(" in e.source]
        assert all(e.want for e in prints), (page.name, [e.source for e in prints if not e.want])


@pytest.mark.e2e  # each page's whole session, as a reader runs it
@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_guide_page_outputs(page, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)           # pages that save files write them here
    text = page.read_text(encoding="utf-8")
    test = doctest.DocTestParser().get_doctest(text, {"__name__": "__guide__"}, page.name,
                                               str(page), 0)
    runner = doctest.DocTestRunner(checker=FloatChecker(), optionflags=OPTIONFLAGS)
    report = []
    try:
        runner.run(test, out=report.append)
    finally:
        plt.close("all")
        test.globs.clear()
    result = runner.summarize(verbose=False)
    assert result.failed == 0, (f"{result.failed} of {result.attempted} examples of "
                                f"{page.name} failed:\n" + "".join(report))
