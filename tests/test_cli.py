import shutil
import subprocess
import sys

import pytest

from quadctl.cli import main


def test_simulate_prints_metrics(capsys):
    assert main(["simulate", "--controller", "pid:apso", "--t-final", "3"]) == 0
    out = capsys.readouterr().out
    assert "Settling time (s)" in out and "Roll angle" in out and "Altitude" in out


def test_unknown_controller_is_an_error():
    with pytest.raises(SystemExit):
        main(["simulate", "--controller", "lqr"])


@pytest.mark.e2e
def test_console_script_installed():
    exe = shutil.which("quadctl")
    if exe is None:
        pytest.skip("quadctl console script not on PATH (package not installed)")
    r = subprocess.run([exe, "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "reproduce" in r.stdout


@pytest.mark.e2e
@pytest.mark.parametrize("module", ["quadctl", "quadctl.cli"])
def test_module_entry_point(module):
    r = subprocess.run([sys.executable, "-m", module, "simulate", "--help"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "--controller" in r.stdout


def test_module_entry_point_in_process(monkeypatch, capsys):
    """``python -m quadctl`` runs the command (in this process: the e2e tier starts it as
    a process)."""
    import runpy

    monkeypatch.setattr(sys, "argv", ["quadctl", "simulate", "--help"])
    with pytest.raises(SystemExit) as e:
        runpy.run_module("quadctl", run_name="__main__", alter_sys=True)
    assert e.value.code == 0 and "--controller" in capsys.readouterr().out


def test_version(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"quadctl {version('quadctl')}"


def test_simulate_voltage_level_backstepping(capsys):
    assert main(["simulate", "--controller", "backstepping", "--t-final", "2"]) == 0
    assert "Settling time (s)" in capsys.readouterr().out


def test_tune_prints_gains(capsys):
    assert main(["tune", "--method", "pso", "--maxiter", "2", "--popsize", "4", "--t-final", "2",
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "TuningResult pso" in out and "| roll_kp |" in out


def test_codegen_writes_the_c_files(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["codegen", "--controller", "smc", "--position", "--precision", "single",
                 "--dt", "0.002", "--out", str(out)]) == 0
    h = (out / "smc.h").read_text()
    assert "int smc_step(" in h and "#define SMC_NXC 3" in h and "SMC_DT = 0.002 s" in h
    assert "#define smc_real float" in (out / "smc.c").read_text()
    assert "smc_step" in capsys.readouterr().out


def test_codegen_refuses_a_voltage_law_in_the_position_loop(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["codegen", "--controller", "backstepping", "--position",
              "--out", str(tmp_path)])
    assert info.value.code == 2
    assert "wrench" in capsys.readouterr().err


def test_codegen_for_flight_clamps_and_outputs_rotor_speeds(tmp_path, capsys):
    out = tmp_path / "esc"
    assert main(["codegen", "--controller", "pid", "--clamp", "--rotor-speeds",
                 "--out", str(out)]) == 0
    h = next(out.glob("*.h")).read_text()
    assert "clamped to the actuator limits" in h and "u[0] Omega1 [rad/s]" in h
    assert "outputs rotor speeds" in capsys.readouterr().out


# ----------------------------------------------------------------------------
# the command line's names and defaults are Python's
# ----------------------------------------------------------------------------
def _csv(path):
    import csv

    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def _column(path, name):
    head, rows = _csv(path)
    i = head.index(name)
    return [float(r[i]) for r in rows]


@pytest.mark.parametrize("cli, law, model", [
    ("backstepping", "Backstepping()", "QuadrotorModel(actuation='voltage')"),
    ("backstepping-voltage", "Backstepping()", "QuadrotorModel(actuation='voltage')"),
    ("backstepping-wrench", "Backstepping(level='wrench')", "QuadrotorModel()"),
])
def test_backstepping_names_are_the_python_levels(tmp_path, cli, law, model):
    import quadctl as qc
    from quadctl import Backstepping, QuadrotorModel  # noqa: F401  (eval below)

    out = tmp_path / "o"
    assert main(["simulate", "--controller", cli, "--t-final", "0.5", "--out", str(out)]) == 0
    ref = qc.simulate(eval(model), eval(law), qc.Scenario.tilt(15, t_final=0.5))
    for name in ("phi", "theta", "z"):
        assert _column(out / "response.csv", name) == pytest.approx(ref[name].tolist(),
                                                                    abs=1e-12), name


def test_every_command_defaults_to_the_python_actuators():
    import quadctl as qc
    from quadctl.cli import _parser

    p = _parser()
    python = "ideal" if qc.QuadrotorModel().ideal_actuators else "limited"
    for cmd in ("simulate", "tune"):
        assert p.parse_args([cmd]).actuators == python, cmd
        assert p.parse_args([cmd, "--ideal"]).actuators == "ideal", cmd
        assert p.parse_args([cmd, "--angle", "20"]).angle == 20.0


def test_per_axis_tilt(tmp_path):
    import math

    out = tmp_path / "o"
    assert main(["simulate", "--roll", "20", "--yaw", "-120", "--t-final", "0.01",
                 "--out", str(out)]) == 0
    first = {n: _column(out / "response.csv", n)[0] for n in ("phi", "theta", "psi")}
    # --pitch not given: --angle's default, 15 deg, as Scenario.tilt((20, 15, -120))
    assert first == pytest.approx({"phi": math.radians(20), "theta": math.radians(15),
                                   "psi": math.radians(-120)}, abs=1e-15)
    with pytest.raises(SystemExit) as e:
        main(["simulate", "--pitch", "95"])
    assert e.value.code == 2


def test_metrics_csv_holds_the_numbers_not_the_display(tmp_path):
    import math

    import quadctl as qc

    out = tmp_path / "o"
    assert main(["simulate", "--t-final", "4", "--out", str(out)]) == 0
    head, rows = _csv(out / "metrics.csv")
    ref = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=4.0))
    info = ref.stepinfo()
    got = {(r[1], r[2]): float(r[head.index("Value")]) for r in rows}
    rise = info["phi"].RiseTime
    assert got[("phi", "Rise time")] == rise           # every digit: == the float itself
    assert len(repr(rise)) > 6 or rise == round(rise, 3)
    over = got[("z", "Overshoot")]
    assert over == info["z"].Overshoot or (math.isnan(over) and math.isnan(info["z"].Overshoot))


def test_gains_command_exports_a_preset_and_reads_it_back(tmp_path, capsys):
    import json

    import quadctl as qc

    g = tmp_path / "smc.json"
    assert main(["gains", "--controller", "sliding-mode", "--save", str(g)]) == 0
    out = capsys.readouterr().out
    data = json.loads(g.read_text(encoding="utf-8"))
    assert data["format"] == "quadctl-gains/2" and data["controller"] == "smc"
    assert data["gains"] == qc.SlidingMode().gains.to_dict()
    assert "| c_phi |" in out or "| " + next(iter(data["gains"])) + " |" in out
    # printed from the file: the same numbers
    assert main(["gains", "--gains", str(g)]) == 0
    assert "gains of the gains file" in capsys.readouterr().out
    # an output path that is a folder: refused before any work, exit 2
    with pytest.raises(SystemExit) as e:
        main(["gains", "--save", str(tmp_path)])
    assert e.value.code == 2


def test_simulate_out_writes_the_gains_flown(tmp_path):
    import json

    import quadctl as qc

    out = tmp_path / "o"
    assert main(["simulate", "--controller", "pid:pso", "--t-final", "0.1", "--out",
                 str(out)]) == 0
    data = json.loads((out / "gains.json").read_text(encoding="utf-8"))
    assert data["gains"] == qc.PID.preset("pso").gains.to_dict()
    assert data["controller"] == "pid:pso" and data["actuators"] == "limited"


def test_a_format_1_gains_file_keeps_its_meaning(tmp_path):
    """quadctl-gains/1 files named the wrench level "backstepping"."""
    import json

    import quadctl as qc

    g = tmp_path / "old.json"
    gains = {**qc.Backstepping(level="wrench").gains.to_dict(), "a1_phi": 3.0}
    g.write_text(json.dumps({"format": "quadctl-gains/1", "controller": "backstepping",
                             "gains": gains}), encoding="utf-8")
    out = tmp_path / "o"
    assert main(["simulate", "--gains", str(g), "--t-final", "0.3", "--out", str(out)]) == 0
    ref = qc.simulate(qc.QuadrotorModel(), qc.Backstepping(level="wrench").with_gains(**gains),
                      qc.Scenario.tilt(15, t_final=0.3))
    assert _column(out / "response.csv", "phi") == pytest.approx(ref["phi"].tolist(), abs=1e-12)
    assert json.loads((out / "gains.json").read_text())["controller"] == "backstepping-wrench"
    g.write_text(json.dumps({"format": "quadctl-gains/9", "controller": "smc", "gains": {}}))
    with pytest.raises(SystemExit):
        main(["simulate", "--gains", str(g)])
