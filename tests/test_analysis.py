"""The analysis/ scripts (one per thesis section) run as they are, and call the
study's sections (quadctl.thesis.study) instead of re-implementing them."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "analysis").glob("section_*.py"))


@pytest.mark.slow  # each runs a quick section of the study (the study itself is tested too)
@pytest.mark.e2e
@pytest.mark.study
@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_analysis_script_runs(script):
    args = [sys.executable, str(script), "--quick"]
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Table" in r.stdout or "|" in r.stdout


def test_every_section_has_a_script():
    assert [s.stem for s in SCRIPTS] == ["section_5_1_pid", "section_5_2_backstepping",
                                         "section_5_3_smc", "section_5_4_comparison"]


@pytest.mark.parametrize("script", SCRIPTS, ids=[s.stem for s in SCRIPTS])
def test_scripts_call_the_study_sections(script):
    src = script.read_text(encoding="utf-8")
    assert "from quadctl.thesis.study import" in src and "section_" in src
    assert "qc.tune(" not in src  # the tunings are the section's, not re-done here
