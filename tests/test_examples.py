"""The gallery examples and the documentation's code blocks run as written.

* every ``examples/plot_*.py`` runs as a plain script in a subprocess
  (``MPLBACKEND=Agg``), as ``python examples/plot_x.py`` would;
* the ``.. code-block:: python`` blocks of ``docs/getting_started.rst``,
  ``docs/reproduction.rst`` and ``docs/user_guide/*.rst`` run page by page, each page's blocks in order in
  one fresh interpreter (a block with ``:class: no-run`` is skipped).

Both use the compile cache of the test session (``QUADCTL_CACHE``, set by
``conftest.py``), which the subprocesses inherit.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("plot_*.py"))
DOC_PAGES = sorted([ROOT / "docs" / "getting_started.rst", ROOT / "docs" / "reproduction.rst",
                    *(ROOT / "docs" / "user_guide").glob("*.rst")])
DOC_PAGES = [p for p in DOC_PAGES if p.is_file() and ".. code-block:: python" in p.read_text("utf-8")]
TIMEOUT = 300  # seconds per script; each is meant to take well under 30 s


def _env():
    env = dict(os.environ)
    env["MPLBACKEND"] = "Agg"
    env.setdefault("PYTHONHASHSEED", "0")
    # run against this checkout even if quadctl is not installed
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _run(args, cwd):
    proc = subprocess.run([sys.executable, *args], cwd=cwd, env=_env(), capture_output=True,
                          text=True, timeout=TIMEOUT)
    if proc.returncode != 0:
        pytest.fail(f"exit code {proc.returncode}\n--- stdout (tail) ---\n"
                    f"{proc.stdout[-3000:]}\n--- stderr (tail) ---\n{proc.stderr[-6000:]}",
                    pytrace=False)
    return proc


def code_blocks(text: str) -> list[str]:
    """The runnable ``.. code-block:: python`` blocks of an rst text."""
    lines = text.splitlines()
    blocks, i = [], 0
    head = re.compile(r"^(\s*)\.\. code-block:: python\s*$")
    while i < len(lines):
        m = head.match(lines[i])
        if not m:
            i += 1
            continue
        indent = len(m.group(1))
        i += 1
        options = []
        while i < len(lines) and lines[i].strip().startswith(":") and \
                len(lines[i]) - len(lines[i].lstrip()) > indent:
            options.append(lines[i].strip())
            i += 1
        body = []
        while i < len(lines) and (not lines[i].strip()
                                  or len(lines[i]) - len(lines[i].lstrip()) > indent):
            body.append(lines[i])
            i += 1
        while body and not body[-1].strip():
            body.pop()
        while body and not body[0].strip():
            body.pop(0)
        if any(re.match(r":class:.*\bno-run\b", o) for o in options):
            continue
        code = [ln for ln in body if ln.strip()]
        if not code:
            continue
        cut = min(len(ln) - len(ln.lstrip()) for ln in code)
        blocks.append("\n".join(ln[cut:] for ln in body))
    return blocks


def test_code_block_parser():
    text = """Title

.. code-block:: python

   x = 1
   if x:
       y = 2

text

.. code-block:: python
   :class: no-run

   raise SystemExit

.. code-block:: bash

   echo no
"""
    assert code_blocks(text) == ["x = 1\nif x:\n    y = 2"]


def test_there_are_enough_examples():
    assert len(EXAMPLES) >= 6, [p.name for p in EXAMPLES]
    for path in EXAMPLES:
        src = path.read_text(encoding="utf-8")
        assert src.startswith('"""\n'), f"{path.name}: must start with the gallery docstring"
        title = src.splitlines()[1:3]
        assert title[0].strip() and set(title[1].strip()) == {"="}, \
            f"{path.name}: the docstring must open with a title underlined by '='"


_HEAVY = {"plot_robustness.py", "plot_waypoint_mission.py"}  # about a minute each


@pytest.mark.e2e
@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.name in _HEAVY else p
                                  for p in EXAMPLES], ids=[p.name for p in EXAMPLES])
def test_example_runs(path, tmp_path):
    _run([str(path)], cwd=tmp_path)


@pytest.mark.e2e
@pytest.mark.parametrize("page", DOC_PAGES, ids=[str(p.relative_to(ROOT)) for p in DOC_PAGES])
def test_doc_code_blocks_run(page, tmp_path):
    blocks = code_blocks(page.read_text(encoding="utf-8"))
    assert blocks, f"{page.name}: every python code block is marked no-run"
    script = tmp_path / "snippets.py"
    script.write_text("\n\n".join(f"# --- block {i + 1} ---\n{b}" for i, b in enumerate(blocks)),
                      encoding="utf-8")
    _run([str(script)], cwd=tmp_path)
