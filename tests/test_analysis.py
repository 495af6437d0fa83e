"""The analysis/ scripts (one per thesis section) run as they are, and call the
study's sections (quadctl.thesis.study) instead of re-implementing them."""

import runpy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "analysis").glob("section_*.py"))
# the section each script runs, and the quick study's key of it where the script asks
# for exactly what the study computed (5.4: the study passes the readings the law
# sections chose, the script the defaults, so that one runs for real)
SECTION = {"section_5_1_pid": ("section_pid", "pid"),
           "section_5_2_backstepping": ("section_backstepping", "backstepping"),
           "section_5_3_smc": ("section_smc", "smc"),
           "section_5_4_comparison": ("section_comparison", None)}


@pytest.mark.filterwarnings("ignore:FigureCanvasAgg is non-interactive")  # plt.show() on Agg
@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_analysis_script_runs(script, quick_study, monkeypatch, capsys):
    """Each script as ``python analysis/<script> --quick`` runs it (``__main__``, its
    arguments, its calls, its printing), in this process; the section it asks for is
    the session's quick study's when asked with the study's configuration."""
    from quadctl.thesis import study

    name, key = SECTION[script.stem]
    compute = getattr(study, name)
    asked = []

    def section(config=None, **kw):
        asked.append(config)
        if key is not None and config == quick_study.config and set(kw) <= {"progress"}:
            return quick_study.section(key)
        return compute(config, **kw)

    monkeypatch.setattr(study, name, section)
    monkeypatch.setattr(sys, "argv", [str(script), "--quick"])
    monkeypatch.chdir(ROOT)
    runpy.run_path(str(script), run_name="__main__")
    out = capsys.readouterr().out
    assert [c.quick for c in asked] == [True]   # one section, the quick one
    assert "Table" in out or "|" in out


def test_every_section_has_a_script():
    assert [s.stem for s in SCRIPTS] == ["section_5_1_pid", "section_5_2_backstepping",
                                         "section_5_3_smc", "section_5_4_comparison"]


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_scripts_call_the_study_sections(script):
    src = script.read_text(encoding="utf-8")
    assert "from quadctl.thesis.study import" in src and "section_" in src
    assert "qc.tune(" not in src  # the tunings are the section's, not re-done here
