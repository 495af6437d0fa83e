"""report.html in a real browser: headless Chromium at a laptop's 1280 x 800 window
shows the findings summary on its first screen, and every figure loads.

The report is built from constructed study data (a comparison table of the
full study's size, the PID tables the claims read, one figure), so the test
takes seconds.  Chromium runs as a subprocess (no Python package needed): the
page gets a small script that measures the layout after the load event and
writes the measurements into the DOM, which ``--dump-dom`` prints.  A
screenshot of the first screen is written next to the report
(``first_screen.png``).  Skipped when no Chromium is installed (Debian:
``apt-get install chromium``; or set ``QUADCTL_CHROMIUM`` to its path), an
error instead with ``QUADCTL_REQUIRE_CHROMIUM=1`` (the CI script sets it).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess

import pytest

from quadctl.thesis.report import SUMMARY_TITLE, Study, write_report, write_section
from quadctl.thesis.study import Block, Section, StudyConfig

WIDTH, HEIGHT = 1280, 800


def _chromium():
    for p in (os.environ.get("QUADCTL_CHROMIUM"), shutil.which("chromium"),
              shutil.which("chromium-browser"), shutil.which("google-chrome")):
        if p and os.path.exists(p):
            return p
    return None


CHROMIUM = _chromium()
_MISSING = ("no Chromium installed (Debian: apt-get install chromium; or set "
            "QUADCTL_CHROMIUM to its path)")
if CHROMIUM is None and os.environ.get("QUADCTL_REQUIRE_CHROMIUM") == "1":
    raise RuntimeError(_MISSING + "; QUADCTL_REQUIRE_CHROMIUM=1 asks for the browser test")
pytestmark = [pytest.mark.e2e, pytest.mark.skipif(CHROMIUM is None, reason=_MISSING)]

_MEASURE = """<script>
window.addEventListener("load", function () {
  var h = [].slice.call(document.querySelectorAll("h2"))[0];
  var table = h ? h.nextElementSibling : null;
  while (table && table.tagName !== "TABLE" && table.tagName !== "H2") {
    table = table.nextElementSibling;
  }
  var imgs = [].slice.call(document.images);
  var box = function (e) { var r = e.getBoundingClientRect(); return [r.top, r.bottom]; };
  var out = {viewport: [innerWidth, innerHeight], h2: h ? h.textContent : null,
             h2_box: h ? box(h) : null,
             table_box: table && table.tagName === "TABLE" ? box(table) : null,
             rows: table ? table.querySelectorAll("tbody tr").length : 0,
             images: imgs.length,
             loaded: imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length};
  var pre = document.createElement("pre");
  pre.id = "quadctl-measure";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def _run_chromium(tmp_path, *args):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
           f"--window-size={WIDTH},{HEIGHT}", "--hide-scrollbars",
           "--virtual-time-budget=10000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _study(out):
    """A comparison section of the full study's size, as records (the findings read
    those) with the tables the study builds from them."""
    import matplotlib.pyplot as plt

    from quadctl.thesis.findings import Outcome
    from quadctl.thesis.records import GainSetCost, Measure, RunOutcome
    from quadctl.thesis.study import _comparison_tables, _pid_costs_table

    acts = ("ideal", "limited", "limited, priority")
    scen = {"15°": (15, None, False), "55°": (55, None, False),
            "15°, disturbances": (15, None, True), "55°, 550 g": (55, 0.55, False)}
    laws = {"PID (APSO gains)": "pid", "Backstepping": "backstepping", "Sliding mode": "smc"}
    outcomes = []
    for a in acts:
        for s, (tilt, mass, disturbed) in scen.items():
            for c, law in laws.items():
                crash = a == "limited" and tilt == 55 and law != "backstepping"
                end = (Outcome("saturated and falling", 0.11, "z") if crash
                       else Outcome("recovers", 1.7, "yaw"))
                outcomes.append(RunOutcome(
                    c, law, "thesis", s, tilt, mass, disturbed, end,
                    tuple(Measure(v) for v in (1.5, 1.4, 1.7, 1.5)),
                    tuple(Measure(0.0) for _ in range(4)), 0.07, False,
                    0.3 if crash else 0.0, actuators=a))
    costs = [GainSetCost(label, source, method, cost) for label, source, method, cost in (
        ("thesis T&E", "thesis", "trial_and_error", 0.129),
        ("thesis PSO", "thesis", "pso", 0.128), ("thesis APSO", "thesis", "apso", 0.0674),
        ("quadctl PSO", "quadctl", "pso", 0.0338), ("quadctl APSO", "quadctl", "apso", 0.0358))]
    comparison, _ = _comparison_tables(outcomes)
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot([0, 1, 2], [3, 3.5, 1], label="PID (APSO gains)")
    ax.legend()
    sec = Section(key="comparison", title="5.4 Comparison: PID vs backstepping vs sliding mode",
                  content=(Block("table", "comparison"), Block("figure", "Comparison 55°")),
                  tables={"comparison": comparison, "pid costs": _pid_costs_table(costs)},
                  figures={"Comparison 55°": fig}, records=(*outcomes, *costs))
    paths = write_section(sec, out)
    return Study(StudyConfig.make(quick=True), out, (sec,), figure_paths=paths)


def check_first_screen(report_html, tmp_path, *, min_rows=5):
    """Open a report.html in headless Chromium at 1280 x 800 and check its first screen:
    the findings summary (heading and whole table) is on it and every image loads.
    Writes ``first_screen.png`` next to the page; returns the measurements."""
    page = report_html.read_text(encoding="utf-8")
    probe = tmp_path / "probe.html"
    probe.write_text(page.replace("</body>", _MEASURE + "</body>"), encoding="utf-8")
    r = _run_chromium(tmp_path, "--dump-dom", probe.as_uri())
    m = re.search(r'<pre id="quadctl-measure">([^<]*)</pre>', r.stdout)
    assert m, f"Chromium printed no measurements (exit {r.returncode}): {r.stderr[-2000:]}"
    got = json.loads(m.group(1).replace("&quot;", '"'))
    width, height = got["viewport"]
    assert width == WIDTH and 500 <= height <= HEIGHT      # the window minus its own bars
    assert got["h2"] == SUMMARY_TITLE                       # the first section is the summary
    top, bottom = got["h2_box"]
    assert 0 <= top < height, got
    # the whole summary table is on the first screen, not only its heading
    assert got["table_box"] is not None and got["rows"] >= min_rows, got
    assert got["table_box"][1] <= height, got
    assert got["images"] >= 1 and got["loaded"] == got["images"], got
    shot = report_html.parent / "first_screen.png"
    r = _run_chromium(tmp_path, f"--screenshot={shot}", report_html.as_uri())
    assert shot.is_file() and shot.stat().st_size > 10_000, r.stderr[-2000:]
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return got


def test_first_screen_shows_the_findings_and_the_figures_load(tmp_path):
    out = tmp_path / "report"
    write_report(_study(out))
    check_first_screen(out / "report.html", tmp_path)
