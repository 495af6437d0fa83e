"""The chapter-5 reproduction: `quadctl reproduce --quick` end to end, the
claims its report makes, derived again from the report's own tables, and the
split into sections that return data and a report that renders them."""

import csv
import importlib
import io
import os
import re
import sys
import warnings

import matplotlib
import pytest
from matplotlib.figure import Figure

from quadctl._progress import Progress
from quadctl.channels import state_names
from quadctl.tables import Table
from quadctl.thesis import TABLES, distance
from quadctl.thesis.report import Study, render_html, render_markdown, write_report, write_section
from quadctl.thesis.study import (OVERSHOOT_FREE, Block, Section, StudyConfig, section_distance,
                                  section_findings)


@pytest.fixture(scope="module", params=[
    pytest.param("tiny", marks=pytest.mark.xdist_group("tiny_study")),
    pytest.param("quick", marks=[pytest.mark.study, pytest.mark.xdist_group("quick_study")])])
def report(request):
    """A report folder of ``quadctl reproduce``, each run once per session: at the smoke
    budget (conftest.py's ``tiny_study``, the default tier) and at the quick one
    (``quadctl reproduce --quick``: ``quick_study``, the study tier).  The checks below
    hold at any budget."""
    return request.getfixturevalue(f"{request.param}_study").out


def _csv(report, name):
    with open(report / "tables" / f"{name}.csv", encoding="utf-8") as fh:
        return list(csv.reader(fh))


def _num(s):
    try:
        return float(s)
    except ValueError:
        return None


def test_report_has_every_table(report):
    md = (report / "report.md").read_text(encoding="utf-8")
    assert "Sections that failed" not in md
    for n in TABLES:
        assert re.search(rf"Table {re.escape(n)}\b", md), n
        assert (report / "tables" / f"table_{n.replace('.', '_')}.csv").exists(), n
    assert list((report / "figures").glob("*.png"))
    html = (report / "report.html").read_text(encoding="utf-8")
    assert "data:image/png;base64," in html and "<table>" in html


def test_unstable_runs_never_show_numbers(report):
    for row in _csv(report, "comparison")[1:]:
        if row[3].startswith("unstable"):
            assert row[8] == "unstable"
    # eqs 4.7-4.10 as printed (positive feedback) diverge: every cell says so
    rows = _csv(report, "pid_as_printed")[1:]
    assert rows and all(cell.startswith("unstable (t = ") for r in rows for cell in r[1:])


def _findings(report):
    return {r[0]: r[2] for r in _csv(report, "findings")[1:]}


def test_claim_lowest_cost(report):
    rows = [r for r in _csv(report, "pid_costs")[1:] if r[0].startswith("thesis")]
    best = min(rows, key=lambda r: float(r[1]))[0]
    assert _findings(report)["pid_lowest_cost"] == best


@pytest.mark.parametrize("key,tables", [("backstepping", ("5.6", "5.7", "5.8", "5.9")),
                                        ("smc", ("5.11", "5.12", "5.13", "5.14"))])
def test_claim_overshoot_free_channels(report, key, tables):
    free = []
    for t, ch in zip(tables, state_names()):
        row = next(r for r in _csv(report, f"table_{t.replace('.', '_')}")
                   if r[0].startswith("Overshoot"))
        v = 0.0 if row[2] == "≈ 0" else _num(row[2])   # below the display tolerance
        if v is not None and v < OVERSHOOT_FREE:
            free.append(ch)
    assert _findings(report)[f"{key}_overshoot_free"] == (" ".join(free) or "none")


def test_claim_55_degrees(report):
    f = _findings(report)
    rows = [r for r in _csv(report, "comparison")[1:] if r[1] == "55°"]
    assert len(rows) == 3 * len({r[0] for r in rows})  # three controllers per actuator model
    for row in rows:
        act, cname, status, settling = row[0], row[2], row[3], row[4:8]
        slug = lambda s: re.sub(r"[^a-z0-9]+", "_", s.lower()).strip("_")  # noqa: E731
        key = f"55deg_{slug(cname)}_{slug(act)}"
        word = status.split(" (", 1)[0].replace(" ", "-")   # "saturated-and-falling"...
        assert f[key] == word
        # "recovers" exactly when every channel settled (a number in each settling column)
        if not status.startswith("unstable"):
            assert (status == "recovers") == all(_num(v) is not None for v in settling)


def test_beyond_the_thesis_section(report):
    """One Table and two figures; with rotor limits the saturation-aware laws recover from
    at least the tilts the plain laws do (a kept torque can only help levelling)."""
    md = (report / "report.md").read_text(encoding="utf-8")
    assert "## Beyond the thesis: which law works where" in md
    rows = _csv(report, "beyond_the_thesis")
    head, body = rows[0], {r[0]: r for r in rows[1:]}
    from quadctl.thesis.beyond import LAWS

    # the thesis's three at least (the tiny study flies those; the quick one all LAWS)
    assert {"Backstepping", "PID", "Sliding mode"} <= set(body) <= set(LAWS)
    limited = head.index("largest tilt, limited (deg)")
    aware = head.index("largest tilt, limited, saturation-aware (deg)")
    assert body["PID"][aware] == "—"
    for law in set(body) - {"PID"}:
        assert float(body[law][aware]) >= float(body[law][limited])
    for name in ("beyond_recoverable_tilt", "beyond_success_and_cost"):
        assert (report / "figures" / f"{name}.png").exists()


@pytest.mark.slow       # 6 s: two regions of attraction of three laws
def test_beyond_region_is_the_campaigns_region_of_attraction():
    """The beyond section's region of attraction (one batch per law, its plant's numbers
    compiled in) recovers and diverges exactly where quadctl.campaigns'
    region_of_attraction (the campaign loop) does."""
    from quadctl import PID, QuadrotorModel, QuadrotorParams, SlidingMode
    from quadctl.campaigns import region_of_attraction
    from quadctl.thesis import beyond
    from quadctl.thesis.readings import REPRODUCTION
    from quadctl.thesis.scenarios import REALISTIC_OMEGA_MAX, study_scenario

    limited = QuadrotorParams(omega_max=REALISTIC_OMEGA_MAX)
    grid = {"PID, limited": (QuadrotorModel(), PID.preset("apso", **REPRODUCTION["pid"]
                                                          .law_options()), limited),
            "Sliding mode, limited, saturation-aware": (
                QuadrotorModel(limited), SlidingMode(error_units="deg", saturation="priority"))}
    angles = beyond.BUDGETS["quick"].roa_angles
    template = study_scenario(0.0, name="level, z 3 -> 4 m")
    ours = beyond._region(grid, angles, template, None)
    theirs = region_of_attraction(grid, roll=angles, pitch=angles, scenario=template,
                                  rotor=False)
    for lab in grid:
        assert (ours.recovered[lab] == theirs.recovered[lab]).all(), lab
        assert (ours.diverged[lab] == theirs.diverged[lab]).all(), lab
        assert ours.largest_tilt(lab) == theirs.largest_tilt(lab)
    assert not ours.recovered["PID, limited"].all()     # the grid has both outcomes


def test_report_leads_with_the_findings(report):
    """report.md's first section judges the thesis's claims, on one screen, and every
    status of a run that does not recover names what it does instead."""
    from quadctl.thesis.findings import OUTCOMES
    from quadctl.thesis.report import SUMMARY_TITLE

    lines = (report / "report.md").read_text(encoding="utf-8").splitlines()
    heads = [i for i, ln in enumerate(lines) if ln.startswith("## ")]
    assert lines[heads[0]] == f"## {SUMMARY_TITLE}" and heads[1] <= 25
    rows = [ln for ln in lines[heads[0]:heads[1]] if ln.startswith("| ") and "**" in ln]
    assert len(rows) >= 8
    for ln in rows:
        verdict = ln.split(" | ")[1].strip("*")
        assert verdict in ("confirmed", "not confirmed") or \
            verdict.startswith(("depends on ", "not confirmed (holds: "))
    assert "Central claim" in rows[0]            # the headline claim and its answer first
    for name in ("comparison", "comparison_variants", "backstepping_scenarios", "smc_scenarios"):
        for row in _csv(report, name)[1:]:
            status = row[3] if name.startswith("comparison") else row[1]
            assert status.split(" (", 1)[0] in OUTCOMES, status


@pytest.mark.e2e  # a browser process
def test_report_html_first_screen_in_a_browser(report, tmp_path):
    """The quick run's report.html in headless Chromium: the summary fills the first
    screen of a 1280 x 800 window and all its figures load (skipped without Chromium)."""
    from test_report_browser import CHROMIUM, check_first_screen

    if CHROMIUM is None:
        pytest.skip("no Chromium installed (Debian: apt-get install chromium)")
    got = check_first_screen(report / "report.html", tmp_path, min_rows=8)
    assert got["images"] == len(list((report / "figures").glob("*.png")))


def test_claim_mass_uncertainty(report):
    bad = [f"{r[0]} {r[1]}" for r in _csv(report, "pid_mass_uncertainty")[1:]
           if r[2] == "unstable"]
    assert _findings(report)["pid_mass_unstable"] == ("; ".join(bad) or "none")


def test_distance_definition():
    assert distance(1.0, 1.0) == 0.0
    assert distance(0.0, 0.0) == 0.0
    assert distance(2.0, 1.0) == pytest.approx(0.5)
    assert distance("unstable (t = 1 s)", 1.0) == 1.0
    assert distance(0.2, 0.0, "Overshoot") == pytest.approx(0.2)  # 1 % floor
    assert distance(0.05, "≈ 0", "SteadyStateError", "phi") == 0.0
    assert distance(0.5, "≈ 0", "SteadyStateError", "phi") == 1.0
    assert distance(0.02, "≈ 0", "SteadyStateError", "z") == 1.0


# -----------------------------------------------------------------------------
# sections return data; the report renders them
# -----------------------------------------------------------------------------
def _toy_section():
    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1], [1, 0])
    t = Table(["", "a"], [["x", "one"], ["y", "≈ 0"]], title="Toy table")
    return Section(key="toy", title="Toy", figures={"Toy figure": fig},
                   tables={"toy table": t},
                   content=(Block("text", "Some **bold** text and `code`."),
                            Block("table", "toy table"), Block("figure", "Toy figure")))


def test_report_renders_a_section_without_side_effects(tmp_path):
    cwd, backend = os.getcwd(), matplotlib.get_backend()
    s = _toy_section()
    paths = write_section(s, tmp_path)
    study = Study(StudyConfig.make(quick=True), tmp_path, (s,), figure_paths=paths)
    md_path = write_report(study)
    assert os.getcwd() == cwd and matplotlib.get_backend() == backend
    assert paths == {"Toy figure": tmp_path / "figures" / "toy_figure.png"}
    assert paths["Toy figure"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(tmp_path / "tables" / "toy_table.csv", encoding="utf-8") as fh:
        assert list(csv.reader(fh)) == [["", "a"], ["x", "one"], ["y", "≈ 0"]]
    md = md_path.read_text(encoding="utf-8")
    assert "## Toy" in md and "![Toy figure](figures/toy_figure.png)" in md
    assert s.tables["toy table"].to_markdown().strip() in md
    page = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "<strong>bold</strong>" in page and "<code>code</code>" in page
    assert "<table>" in page and "data:image/png;base64," in page
    assert study.tables == {"toy table": s.tables["toy table"]}
    assert study.section("toy") is s
    with pytest.raises(KeyError, match="toy"):
        study.section("pid")


def test_markdown_escapes_in_html():
    page = render_html("a <script>x</script> & b")
    assert "<script>" not in page.split("<body>")[1]


def test_unknown_block_kind_is_an_error():
    s = Section(key="bad", title="Bad", content=(Block("video", "x"),))
    with pytest.raises(ValueError, match="video"):
        render_markdown([s])


def test_derived_sections_from_data_alone():
    rows = (dict(table="5.11", channel="phi", column="Sliding mode", metric="SettlingTime",
                 thesis=2.69, ours=2.69, tuned=None),
            dict(table="5.11", channel="phi", column="Sliding mode", metric="RiseTime",
                 thesis=1.0, ours=2.0, tuned=1.5))
    d = section_distance([Section(key="smc", title="SMC", distance_rows=rows)])
    every = d.tables["distance to the thesis"].rows
    assert [r[-1] for r in every] == [0.0, 0.5]
    summary = d.tables["distance summary"].rows
    assert list(summary[0][:4]) == ["Table 5.11", "Roll angle (φ)", 0.25, 0.5]
    f = section_findings([d])
    assert f.claims == {} and len(f.tables["findings"].rows) == 0


def test_sections_are_frozen():
    s = _toy_section()
    with pytest.raises(AttributeError):
        s.title = "other"


def test_study_config_validates():
    with pytest.raises(ValueError, match="pid_budget"):
        StudyConfig(pid_budget=(10, 0))
    with pytest.raises(ValueError, match="jobs"):
        StudyConfig(jobs=0)


def test_runner_is_a_deprecated_alias():
    sys.modules.pop("quadctl.thesis.runner", None)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        runner = importlib.import_module("quadctl.thesis.runner")
    assert any(issubclass(x.category, DeprecationWarning) for x in w)
    from quadctl import thesis

    for name in ("reproduce", "Study", "StudyConfig", "distance"):
        assert getattr(runner, name) is getattr(thesis, name)


def test_progress_reporter():
    out = io.StringIO()
    Progress("quiet", total=3, enabled=False, stream=out).update(3, best=1.0)
    assert out.getvalue() == ""
    bar = Progress("tune apso", total=20, stream=out)  # not a terminal: plain lines
    for n in range(1, 21):
        bar.update(n, best=1.0 / n)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10  # every tenth of the total
    assert lines[-1].startswith("tune apso: iteration 20/20, best cost 0.05,")
    with pytest.raises(ValueError, match="total"):
        Progress("x", total=-1)


def test_a_section_returns_data_and_touches_nothing(tmp_path, monkeypatch, capfd):
    from quadctl import NMPC
    from quadctl.thesis import study
    from quadctl.thesis.study import section_embedded

    monkeypatch.chdir(tmp_path)
    # the NMPC row at 3 samples: its C builds in seconds (the section's own is timed in
    # tests/test_nmpc_everywhere.py's slow tier)
    monkeypatch.setattr(study, "study_nmpc", lambda: NMPC(horizon=3, rate=25.0))
    backend = matplotlib.get_backend()
    s = section_embedded()
    assert os.getcwd() == str(tmp_path) and matplotlib.get_backend() == backend
    assert list(tmp_path.iterdir()) == []           # no files written
    out, err = capfd.readouterr()
    assert out == "" and err == ""                    # nothing printed
    t = s.tables["embedded cost"]
    assert [r[0] for r in t.rows][:1] == ["PID (Table 5.5)"]
    assert all(isinstance(r[1], int) and r[1] > 0 for r in t.rows)  # flop counts
    assert [b.kind for b in s.content] == ["text", "table"]


def test_reproduce_reports_a_failing_section_and_keeps_the_others(tmp_path, monkeypatch):
    from quadctl.thesis import report

    def toy(key):
        def run(config, *, progress=None, **kw):
            assert isinstance(config, StudyConfig) and config.quick
            t = Table(["", "v"], [["a", key]])
            return Section(key=key, title=f"Section {key}", tables={f"{key} table": t},
                           content=(Block("table", f"{key} table"),))
        return run

    def broken(config, *, progress=None, **kw):
        raise RuntimeError("boom")

    for name in ("section_pid", "section_backstepping", "section_smc", "section_beyond",
                 "section_digital", "section_embedded"):
        monkeypatch.setattr(report, name, toy(name.split("_", 1)[1]))
    monkeypatch.setattr(report, "section_comparison", broken)
    study = report.reproduce(tmp_path / "out", quick=True, progress=False)
    assert study.errors == (("5.4 comparison", "RuntimeError: boom"),)
    assert [s.key for s in study.sections] == ["pid", "backstepping", "smc", "beyond",
                                                "digital", "embedded", "distance", "findings"]
    md = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "**Sections that failed**" in md and "RuntimeError: boom" in md
    for key in ("pid", "backstepping", "smc", "embedded"):
        assert (tmp_path / "out" / "tables" / f"{key}_table.csv").exists()
        assert f"## Section {key}" in md
    assert study.findings["claims"] == {}
