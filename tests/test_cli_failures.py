"""The command line never lies: bad options fail before any work with one line
naming the option and the value (exit 2), Ctrl-C is never swallowed (exit 130,
best-so-far shown, the report marked INTERRUPTED), a failed section is exit 1,
and the report folder is checked before the study and never mixes two runs."""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadctl.cli import main
from quadctl.tables import Table
from quadctl.thesis.study import Block, LawSection, Section


def _usage_error(capsys, argv):
    with pytest.raises(SystemExit) as e:
        main(argv)
    out, err = capsys.readouterr()
    assert e.value.code == 2
    assert "Traceback" not in err and out == ""  # nothing ran, nothing printed
    return err.strip().splitlines()[-1]


# ----------------------------------------------------------------------------
# options: argparse types, before any work
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("argv, option, value", [
    (["simulate", "--angle", "91"], "--angle", "91"),
    (["simulate", "--angle", "-90"], "--angle", "-90"),
    (["simulate", "--angle", "nan"], "--angle", "nan"),
    (["simulate", "--angle", "inf"], "--angle", "inf"),
    (["simulate", "--angle", "1e400"], "--angle", "1e400"),
    (["simulate", "--angle", "fifteen"], "--angle", "fifteen"),
    (["simulate", "--t-final", "0"], "--t-final", "0"),
    (["simulate", "--t-final", "-2"], "--t-final", "-2"),
    (["simulate", "--t-final", "nan"], "--t-final", "nan"),
    (["simulate", "--t-final", "0.0005"], "--t-final", "0.0005"),   # below one step
    (["simulate", "--t-final", "1.0005"], "--t-final", "1.0005"),   # not whole steps
    (["simulate", "--mass", "0"], "--mass", "0"),
    (["simulate", "--plot", "figure.jpeg"], "--plot", "figure.jpeg"),
    (["simulate", "--controller", "lqr"], "--controller", "lqr"),
    (["tune", "--popsize", "1"], "--popsize", "1"),
    (["tune", "--popsize", "2.5"], "--popsize", "2.5"),
    (["tune", "--maxiter", "0"], "--maxiter", "0"),
    (["tune", "--seed", "-1"], "--seed", "-1"),
    (["tune", "--angle", "nan"], "--angle", "nan"),
    (["tune", "--t-final", "0"], "--t-final", "0"),
    (["tune", "--gain", "roll_kp=5"], "--gain", "roll_kp=5"),
    (["tune", "--gain", "roll_kp=5:1"], "--gain", "roll_kp=5:1"),
    (["tune", "--gain", "roll_kp=0:10:log"], "--gain", "roll_kp=0:10:log"),
    (["tune", "--gain", "roll_kp=1:nan"], "--gain", "roll_kp=1:nan"),
    (["tune", "--cost", "mse"], "--cost", "mse"),
    (["reproduce", "--jobs", "0"], "--jobs", "0"),
    (["reproduce", "--jobs", "two"], "--jobs", "two"),
    (["reproduce", "--seed", "1.5"], "--seed", "1.5"),
])
def test_bad_option_values_are_one_line_errors_naming_option_and_value(capsys, argv, option,
                                                                        value):
    line = _usage_error(capsys, argv)
    assert line.startswith(f"quadctl {argv[0]}: error: argument {option}")
    assert repr(value) in line or value in line


def test_angle_limit_is_the_euler_singularity_not_a_crash_after_printing(capsys):
    line = _usage_error(capsys, ["simulate", "--angle", "91"])
    assert "90" in line and "singular" in line


def test_controller_choices_are_listed_and_aliases_accepted(capsys):
    line = _usage_error(capsys, ["simulate", "--controller", "lqr"])
    for name in ("pid:apso", "pid:trial_and_error", "smc", "backstepping", "backstepping-wrench"):
        assert name in line
    assert main(["simulate", "--controller", "sliding-mode", "--t-final", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "smc" in out and "Settling time (s)" in out


def test_help_shows_defaults_and_descriptions(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    top = capsys.readouterr().out
    assert e.value.code == 0
    for cmd in ("reproduce", "simulate", "tune"):
        assert cmd in top
    for cmd, default in (("simulate", "(default: 15.0)"), ("tune", "(default: 30)"),
                         ("reproduce", "(default: reproduction)")):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert default in text, cmd
        assert "(default: None)" not in text and "(default: False)" not in text
    with pytest.raises(SystemExit):
        main(["reproduce", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--overwrite" in text and "INTERRUPTED" in text and "130" in text


# ----------------------------------------------------------------------------
# simulate: CSV and PNG, mass, gains in
# ----------------------------------------------------------------------------
def _read_csv(path):
    import csv

    with open(path, encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]


def test_simulate_out_writes_csv_and_png(tmp_path, capsys):
    out = tmp_path / "new" / "run"
    assert main(["simulate", "--t-final", "0.5", "--angle", "20", "--out", str(out)]) == 0
    head, rows = _read_csv(out / "response.csv")
    assert head[0] == "t" and {"phi", "theta", "psi", "z"} <= set(head)
    assert len(rows) == 501                                   # 0.5 s at 1 ms, both ends
    assert rows[0][0] == 0.0 and math.isclose(rows[-1][0], 0.5)
    assert math.isclose(rows[0][head.index("phi")], math.radians(20))  # the initial tilt
    assert rows[0][head.index("z")] == 3.0
    assert (out / "response.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    metrics = (out / "metrics.csv").read_text(encoding="utf-8")
    assert "Settling time" in metrics and "phi" in metrics
    err = capsys.readouterr().err
    assert "response.csv" in err and "replacing" not in err
    assert main(["simulate", "--t-final", "0.5", "--out", str(out)]) == 0
    assert "replacing the earlier response.csv" in capsys.readouterr().err  # said, not silent


def test_simulate_plot_file(tmp_path):
    assert main(["simulate", "--t-final", "0.2", "--plot", str(tmp_path / "f.png")]) == 0
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


def test_simulate_out_that_is_a_file_fails_before_simulating(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    line = _usage_error(capsys, ["simulate", "--out", str(f)])
    assert "is a file" in line and str(f) in line


def test_simulate_mass_is_the_plant_unless_known(tmp_path):
    # hovering needs m g: a heavier plant the controller does not know about sags
    # below its altitude reference at first; told the mass, the feed-forward holds it
    def z_at(argv, t):
        out = tmp_path / "_".join(argv)
        assert main(["simulate", "--angle", "0", "--t-final", "1", "--out", str(out), *argv]) == 0
        head, rows = _read_csv(out / "response.csv")
        return rows[int(round(t / 1e-3))][head.index("z")]

    nominal, heavy, known = z_at([], 0.3), z_at(["--mass", "0.8"], 0.3), \
        z_at(["--mass", "0.8", "--mass-known"], 0.3)
    assert heavy < nominal
    assert abs(known - nominal) < abs(heavy - nominal)


def _gains_file(path, **data):
    path.write_text(json.dumps(data), encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("content, words", [
    ("not json", ["is not JSON"]),
    ('{"controller": "pid:apso"}', ["must hold"]),
    ('{"controller": "lqr", "gains": {}}', ["'controller' must be one of", "lqr"]),
    ('{"controller": "pid:apso", "gains": {"roll_kq": 1}}', ["roll_kq", "roll_kp"]),
    ('{"controller": "pid:apso", "gains": {"roll_kp": "big"}}', ["roll_kp", "finite number"]),
    ('{"controller": "pid:apso", "gains": {"roll_kp": NaN}}', ["roll_kp", "finite number"]),
])
def test_bad_gains_files_are_usage_errors_naming_the_problem(tmp_path, capsys, content, words):
    f = tmp_path / "g.json"
    f.write_text(content, encoding="utf-8")
    line = _usage_error(capsys, ["simulate", "--gains", str(f)])
    for w in words:
        assert w in line


def test_gains_file_of_another_controller_conflicts_with_controller(tmp_path, capsys):
    f = _gains_file(tmp_path / "g.json", controller="smc", gains={})
    line = _usage_error(capsys, ["simulate", "--gains", f, "--controller", "pid:apso"])
    assert "does not match" in line and "smc" in line
    assert _usage_error(capsys, ["simulate", "--gains", str(tmp_path / "missing.json")])


def test_tune_save_then_simulate_gains(tmp_path, capsys):
    from quadctl.controllers.pid import PID
    from quadctl.model import QuadrotorModel
    from quadctl.scenarios import Scenario
    from quadctl.simulation import simulate

    g = tmp_path / "gains.json"
    assert main(["tune", "--gain", "roll_kp=10:100:log", "--gain", "roll_kd=5:40",
                 "--method", "pso", "--popsize", "4", "--maxiter", "2", "--t-final", "1",
                 "--actuators", "ideal", "--quiet", "--save", str(g)]) == 0
    data = json.loads(g.read_text(encoding="utf-8"))
    assert data["controller"] == "pid:apso" and data["interrupted"] is False
    assert data["tuned"] == ["roll_kp", "roll_kd"] and data["cost"] == "thesis"
    assert 10 <= data["gains"]["roll_kp"] <= 100 and 5 <= data["gains"]["roll_kd"] <= 40
    preset = PID.preset("apso").gains.to_dict()
    assert {k: v for k, v in data["gains"].items() if k not in data["tuned"]} == \
        {k: v for k, v in preset.items() if k not in data["tuned"]}
    capsys.readouterr()

    out = tmp_path / "sim"
    assert main(["simulate", "--gains", str(g), "--ideal", "--t-final", "1", "--out",
                 str(out)]) == 0
    assert "gains of gains.json" in capsys.readouterr().out
    head, rows = _read_csv(out / "response.csv")
    ref = simulate(QuadrotorModel(ideal_actuators=True), PID.preset("apso").with_gains(
        **data["gains"]), Scenario.tilt(15, t_final=1.0))
    i = head.index("phi")
    assert max(abs(r[i] - v) for r, v in zip(rows, ref["phi"].tolist())) < 1e-12

    # tuned with ideal actuators, simulated with limited ones: said, not silent
    assert main(["simulate", "--gains", str(g), "--t-final", "0.2"]) == 0
    assert "tuned with ideal actuators" in capsys.readouterr().err


# ----------------------------------------------------------------------------
# Ctrl-C in tune
# ----------------------------------------------------------------------------
def _interrupt_on_call(monkeypatch, n):
    import quadctl.tuning

    real, calls = quadctl.tuning.evaluate_cost, [0]

    def evaluate_cost(*args, **kw):
        calls[0] += 1
        if calls[0] >= n:
            raise KeyboardInterrupt
        return real(*args, **kw)

    monkeypatch.setattr(quadctl.tuning, "evaluate_cost", evaluate_cost)


def test_tune_interrupted_prints_best_so_far_and_exits_130(tmp_path, capsys, monkeypatch):
    _interrupt_on_call(monkeypatch, 3)
    g = tmp_path / "g.json"
    rc = main(["tune", "--gain", "roll_kp=10:100", "--method", "pso", "--popsize", "4",
               "--maxiter", "50", "--t-final", "0.5", "--quiet", "--save", str(g)])
    out, err = capsys.readouterr()
    assert rc == 130
    assert "INTERRUPTED, best so far" in out and "| roll_kp |" in out
    assert "INTERRUPTED (Ctrl-C)" in err and "Traceback" not in err
    data = json.loads(g.read_text(encoding="utf-8"))
    assert data["interrupted"] is True and 10 <= data["gains"]["roll_kp"] <= 100
    assert main(["simulate", "--gains", str(g), "--t-final", "0.2", "--ideal"]) == 0
    assert "interrupted tuning" in capsys.readouterr().err


def test_tune_interrupted_in_first_batch_says_no_gains(tmp_path, capsys, monkeypatch):
    _interrupt_on_call(monkeypatch, 1)
    g = tmp_path / "g.json"
    rc = main(["tune", "--gain", "roll_kp=10:100", "--method", "pso", "--popsize", "4",
               "--maxiter", "5", "--t-final", "0.5", "--quiet", "--save", str(g)])
    out, err = capsys.readouterr()
    assert rc == 130 and out == "" and not g.exists()
    assert "before any candidate had a finite cost" in err and "Traceback" not in err
    assert "must be finite" not in err   # no NaN gains reach a gains class


@pytest.mark.slow  # a real process and a real SIGINT, timing-dependent (10-40 s)
@pytest.mark.e2e
def test_tune_sigint_in_a_real_process(tmp_path):
    p = subprocess.Popen(
        [sys.executable, "-m", "quadctl", "tune", "--gain", "roll_kp=10:100", "--method", "pso",
         "--popsize", "4", "--maxiter", "200", "--t-final", "0.2", "--save", "g.json"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        t0 = time.monotonic()
        line = ""
        while "iteration" not in line and time.monotonic() - t0 < 120:
            line = p.stderr.readline()       # the first progress line: the swarm is flying
        assert "iteration" in line, "no progress line"
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err[-2000:]
    assert "INTERRUPTED, best so far" in out and "Traceback" not in err
    assert json.loads((tmp_path / "g.json").read_text(encoding="utf-8"))["interrupted"] is True


# ----------------------------------------------------------------------------
# reproduce: interruption, failed sections, the output folder
# ----------------------------------------------------------------------------
_STEPS = ("section_pid", "section_backstepping", "section_smc", "section_comparison",
          "section_beyond", "section_digital", "section_embedded")


def _toy(key):
    def run(config, *, progress=None, **kw):
        t = Table(["", "v"], [["a", key]])
        return Section(key=key, title=f"Section {key}", tables={f"{key} table": t},
                       content=(Block("table", f"{key} table"),))
    return run


class _Tuning:
    """Stands for a TuningResult where only what the report reads matters."""

    def __init__(self, interrupted, n=40):
        from scipy.optimize import OptimizeResult

        self.interrupted, self.n_simulations = interrupted, n
        self.optimizer_result = OptimizeResult(nit=3)
        self.cost = 1.0


def _toys(monkeypatch, **replace):
    from quadctl.thesis import report

    called = []
    for name in _STEPS:
        key = name.split("_", 1)[1]
        f = replace.get(key, _toy(key))

        def run(*a, _f=f, _k=key, **kw):
            called.append(_k)
            return _f(*a, **kw)
        monkeypatch.setattr(report, name, run)
    return called


def test_reproduce_interrupted_writes_a_marked_report_and_exits_130(tmp_path, capsys,
                                                                    monkeypatch):
    def ctrl_c(config, *, progress=None, **kw):
        raise KeyboardInterrupt

    called = _toys(monkeypatch, backstepping=ctrl_c)
    out = tmp_path / "rep"
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out)]) == 130
    assert called == ["pid", "backstepping"]           # the study stopped there
    err = capsys.readouterr().err
    assert "INTERRUPTED" in err and "5.2 backstepping" in err and "Traceback" not in err
    md = (out / "report.md").read_text(encoding="utf-8").splitlines()
    assert "INTERRUPTED" in md[0]
    top = "\n".join(md[:6])
    assert "**INTERRUPTED**" in top and "5.2 backstepping" in top
    assert ("not run: 5.3 sliding mode, 5.4 comparison, beyond the thesis, digital loop, "
            "embedded cost") in top
    run = "\n".join(md).split("## The run", 1)[1]    # after the one-screen findings
    assert "Budget used: no tuning" in run.split("\n## ", 1)[0]
    assert (out / "tables" / "pid_table.csv").exists()
    assert not (out / "tables" / "backstepping_table.csv").exists()
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "INTERRUPTED" in html.split("<body>")[1][:400]


def test_reproduce_stops_on_a_section_whose_tuning_was_interrupted(tmp_path, monkeypatch):
    from quadctl.thesis.report import reproduce

    def smc(config, *, progress=None, **kw):  # tune() returned its best so far (Ctrl-C)
        return LawSection(key="smc", title="smc", tuning=_Tuning(True, n=40),
                          tables={"smc table": Table(["", "v"], [["a", 1]])})

    def bs(config, *, progress=None, **kw):
        return LawSection(key="backstepping", title="bs", tuning=_Tuning(False, n=32))

    called = _toys(monkeypatch, smc=smc, backstepping=bs)
    study = reproduce(tmp_path, quick=True, progress=False)
    assert called == ["pid", "backstepping", "smc"]
    assert study.interrupted.startswith("5.3 sliding mode") and not study.complete
    assert [s.key for s in study.sections][:2] == ["pid", "backstepping"]
    assert "smc" not in [s.key for s in study.sections]     # no numbers from a cut tuning
    assert not (tmp_path / "tables" / "smc_table.csv").exists()
    md = (tmp_path / "report.md").read_text(encoding="utf-8")
    top = md.split("## The run", 1)[1].split("\n## ", 1)[0]  # the run's details
    assert "backstepping APSO: 3 of 4 iterations (population 8), 32 simulations;" in top
    assert "sliding mode APSO: 3 of 4 iterations (population 8), 40 simulations (INTERRUPTED)" in top


def test_study_section_raises_when_its_tuning_was_interrupted(monkeypatch):
    from quadctl.thesis import study

    assert issubclass(study.StudyInterrupted, KeyboardInterrupt)
    t = _Tuning(True)
    with pytest.raises(study.StudyInterrupted) as e:
        study.completed_tuning(t, "smc", "sliding-mode APSO tuning")
    assert e.value.tuning is t and e.value.key == "smc" and "APSO" in e.value.what
    ok = _Tuning(False)
    assert study.completed_tuning(ok, "smc", "x") is ok


def test_reproduce_with_a_failed_section_exits_1_naming_it(tmp_path, capsys, monkeypatch):
    def boom(config, *, progress=None, **kw):
        raise RuntimeError("boom")

    _toys(monkeypatch, comparison=boom)
    assert main(["reproduce", "--quick", "--quiet", "--out", str(tmp_path / "r")]) == 1
    err = capsys.readouterr().err
    assert "5.4 comparison" in err and "RuntimeError: boom" in err


def test_reproduce_complete_exits_0(tmp_path, capsys, monkeypatch):
    _toys(monkeypatch)
    assert main(["reproduce", "--quick", "--quiet", "--out", str(tmp_path / "r")]) == 0
    assert "report written to" in capsys.readouterr().out


def _file(p):
    p.write_text("x")
    return p


def _file_parent(p):
    p.write_text("x")
    return p / "sub"


def _tables_file(p):
    p.mkdir()
    (p / "tables").write_text("x")
    return p


@pytest.mark.parametrize("make", [_file, _file_parent, _tables_file])
def test_reproduce_out_checked_before_any_work(tmp_path, capsys, monkeypatch, make):
    called = _toys(monkeypatch)
    out = make(tmp_path / "o")
    line = _usage_error(capsys, ["reproduce", "--quick", "--out", str(out)])
    assert called == [] and "is a file" in line


def test_reproduce_out_not_creatable(capsys, monkeypatch):
    called = _toys(monkeypatch)
    line = _usage_error(capsys, ["reproduce", "--out", "/proc/quadctl-no-such-folder/x"])
    assert called == [] and "cannot create" in line


def test_earlier_report_refused_unless_overwrite_and_runs_never_mix(tmp_path, capsys,
                                                                    monkeypatch):
    """--overwrite replaces what an earlier run wrote (its manifest) and nothing else: a
    file of the report's kinds that quadctl did not write there, or edited since, makes
    the folder refused (before any work), naming it; other files are left alone."""
    out = tmp_path / "r"
    called = _toys(monkeypatch)
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out)]) == 0
    capsys.readouterr()
    earlier = sorted(p.relative_to(out) for p in out.rglob("*.csv"))
    assert earlier and (out / ".quadctl-manifest.json").is_file()
    (out / "tables" / "README.txt").write_text("mine too")
    (out / "notes.txt").write_text("mine")
    called.clear()
    line = _usage_error(capsys, ["reproduce", "--quick", "--out", str(out)])
    assert "earlier report" in line and "--overwrite" in line and called == []
    # a table of the user's in tables/: refused, named, nothing removed
    (out / "tables" / "mine.csv").write_text("1,2")
    line = _usage_error(capsys, ["reproduce", "--quick", "--out", str(out), "--overwrite"])
    assert "tables/mine.csv" in line and "not write" in line and called == []
    assert sorted(p.relative_to(out) for p in out.rglob("*.csv")) == sorted(
        earlier + [Path("tables/mine.csv")])
    (out / "tables" / "mine.csv").unlink()
    # one of ours, edited since: refused too
    edited = out / earlier[0]
    edited.write_text(edited.read_text() + "\nmy note\n")
    line = _usage_error(capsys, ["reproduce", "--quick", "--out", str(out), "--overwrite"])
    assert str(earlier[0]) in line and called == []
    edited.unlink()

    def ctrl_c(config, *, progress=None, **kw):
        raise KeyboardInterrupt

    _toys(monkeypatch, smc=ctrl_c)
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out), "--overwrite"]) == 130
    assert "removed the" in capsys.readouterr().err
    assert (out / "tables" / "pid_table.csv").exists()
    assert (out / "notes.txt").read_text() == "mine"           # not ours: left alone
    assert (out / "tables" / "README.txt").read_text() == "mine too"
    assert "INTERRUPTED" in (out / "report.md").read_text().splitlines()[0]


def test_an_earlier_report_without_a_manifest_is_not_removed(tmp_path):
    """Files that no manifest lists (a report written by hand, or by a quadctl without
    manifests) are never deleted by overwrite."""
    from quadctl.thesis.report import prepare_out

    out = tmp_path / "r"
    (out / "tables").mkdir(parents=True)
    (out / "report.md").write_text("# an earlier run\n")
    (out / "tables" / "table_5_9.csv").write_text("old")
    with pytest.raises(FileExistsError, match="table_5_9.csv"):
        prepare_out(out, overwrite=True)
    assert (out / "tables" / "table_5_9.csv").read_text() == "old"


def test_empty_report_folders_are_not_an_earlier_report(tmp_path, monkeypatch):
    from quadctl.thesis.report import prepare_out

    (tmp_path / "tables").mkdir()
    (tmp_path / "figures").mkdir()
    assert prepare_out(tmp_path) == tmp_path
    with pytest.raises(TypeError, match="overwrite"):
        prepare_out(tmp_path, overwrite="yes")


def test_cli_codegen_keeps_a_users_file(tmp_path, capsys):
    (tmp_path / "pid_apso.c").write_text("/* mine */")
    line = _usage_error(capsys, ["codegen", "--out", str(tmp_path), "--name", "pid_apso"])
    assert "pid_apso.c" in line and "--overwrite" in line
    assert (tmp_path / "pid_apso.c").read_text() == "/* mine */"
    assert main(["codegen", "--out", str(tmp_path), "--name", "pid_apso", "--overwrite"]) == 0
    capsys.readouterr()
    assert main(["codegen", "--out", str(tmp_path), "--name", "pid_apso"]) == 0
    assert "replaced" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["tune", "--gain", "roll_kp=1:10", "--maxiter", "1", "--popsize", "2", "--save", "{dir}"],
    ["simulate", "--plot", "{dir}/x.png"],
])
def test_an_output_file_that_is_a_folder_is_refused_before_any_work(tmp_path, capsys, argv):
    (tmp_path / "x.png").mkdir()
    argv = [a.replace("{dir}", str(tmp_path)) for a in argv]
    line = _usage_error(capsys, argv)
    assert "is a folder, not a file" in line
