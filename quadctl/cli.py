"""The ``quadctl`` command (also ``python -m quadctl``).

``quadctl reproduce`` re-runs the thesis's chapter 5 and writes a report;
``quadctl simulate`` runs the tilt scenario with one controller, prints its
step metrics and can save the run (CSV) and its figure (PNG);
``quadctl tune`` tunes a controller's gains and can save them as JSON for
``quadctl simulate --gains``; ``quadctl gains`` prints and saves the gains of
a preset or a gains file; ``quadctl codegen`` writes the standalone C source
and header of a law (optionally inside the position loop).

The controller names are Python's: ``backstepping`` is ``qc.Backstepping()``
(the voltage level, on the DC-motor model), ``backstepping-wrench`` its
wrench level; ``--actuators`` defaults to ``limited`` in every command, as
``qc.QuadrotorModel()`` does, and ``--roll``, ``--pitch``, ``--yaw`` set
one axis of the tilt (``Scenario.tilt((roll, pitch, yaw))``).

Every option is checked by argparse before any work starts (a bad value is
a one-line error naming the option and the value, exit status 2).  Exit
status: 0 done, 1 a section of the reproduction failed, 2 a bad argument,
130 interrupted (Ctrl-C) -- an interrupted ``tune`` prints the best gains so
far, an interrupted ``reproduce`` writes a report marked INTERRUPTED.

Gains files (written by ``tune --save``, ``gains --save`` and ``simulate
--out``; read by ``--gains``) are JSON objects::

    {"format": "quadctl-gains/2", "controller": "pid:apso", "gains": {"roll_kp": 84.6, ...}, ...}

``controller`` is a name ``--controller`` accepts; ``gains`` maps gain names
of that controller to numbers (missing gains keep the controller's
defaults).  Other keys (cost, scenario, actuators, interrupted...) describe
where the gains come from and are not needed to read them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

__all__ = ["main", "GAINS_FORMAT"]

GAINS_FORMAT = "quadctl-gains/2"
"""Value of the ``"format"`` key of the gains files ``quadctl tune --save`` and
``quadctl gains --save`` write.  Format 2 names the backstepping levels as Python
does (``backstepping`` = ``qc.Backstepping()``, the voltage level;
``backstepping-wrench``); in format 1 files ``backstepping`` was the wrench level,
and they are read so."""

_LAWS = ("smc", "backstepping", "backstepping-wrench")
_ALIASES = {"pid": "pid:apso", "sliding-mode": "smc", "sliding": "smc", "slidingmode": "smc",
            "sliding-mode-control": "smc", "sm": "smc", "backstepping-voltage": "backstepping"}
_FORMAT1_NAMES = {"backstepping": "backstepping-wrench", "backstepping-wrench": "backstepping-wrench",
                  "backstepping-voltage": "backstepping"}
"""Controller names of ``quadctl-gains/1`` files -> today's names."""
_PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _pid_presets():
    from .controllers.pid import PID_PRESETS

    return tuple(PID_PRESETS)


def _controller_names():
    return tuple(f"pid:{p}" for p in _pid_presets()) + _LAWS


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadctl")
    except PackageNotFoundError:  # running from a checkout that is not installed
        return "unknown"


# ----------------------------------------------------------------------------
# argparse types: plain Python (no numpy), one-line messages naming the value
# ----------------------------------------------------------------------------
def _finite(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def _angle(text):
    v = _finite(text)
    if not abs(v) < 90.0:
        raise argparse.ArgumentTypeError(
            f"must be strictly between -90 and 90 degrees (the Euler-angle model is singular "
            f"at 90), got {text!r}")
    return v


def _yaw(text):
    v = _finite(text)
    if not abs(v) < 180.0:
        raise argparse.ArgumentTypeError(f"must be strictly between -180 and 180 degrees, "
                                         f"got {text!r}")
    return v


def _positive(text):
    v = _finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


def _integer(minimum):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}")
        return v

    parse.__name__ = f"integer >= {minimum}"
    return parse


def _norm(name):
    return name.strip().lower().replace("_", "-").replace(" ", "-").replace(":", "-")


def _controller_name(text):
    """Canonical controller name of a name or alias (``pid-apso``, ``sliding-mode``...);
    an unknown name is returned unchanged, for argparse's choices check to list the choices."""
    key = _norm(text)
    for name in _controller_names():
        if key == _norm(name):
            return name
    return _ALIASES.get(key, text)


def _gain_bound(text):
    """``NAME=LO:HI`` or ``NAME=LO:HI:log`` -> (name, bounds)."""
    name, eq, rng = text.partition("=")
    parts = rng.split(":")
    if not eq or not name.strip() or len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f"expected NAME=LO:HI or NAME=LO:HI:log, got {text!r}")
    try:
        lo, hi = _finite(parts[0]), _finite(parts[1])
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"{text!r}: LO must be < HI")
    if len(parts) == 3:
        if parts[2] != "log":
            raise argparse.ArgumentTypeError(f"{text!r}: the third field can only be 'log'")
        if lo <= 0:
            raise argparse.ArgumentTypeError(f"{text!r}: a log-scale range needs LO > 0")
        return name.strip(), (lo, hi, "log")
    return name.strip(), (lo, hi)


def _plot_path(text):
    p = Path(text)
    if p.suffix.lower() not in _PLOT_SUFFIXES:
        raise argparse.ArgumentTypeError(
            f"the figure file must end in {', '.join(_PLOT_SUFFIXES)}, got {text!r}")
    return p


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in --help, except for flags and options without a default."""

    def _get_help_string(self, action):
        if action.default in (None, False) or action.default is argparse.SUPPRESS:
            return action.help
        return super()._get_help_string(action)


# ----------------------------------------------------------------------------
# building what a command needs (errors here are usage errors, exit 2)
# ----------------------------------------------------------------------------
def _controller(name):
    from .controllers.backstepping import Backstepping
    from .controllers.pid import PID
    from .controllers.smc import SlidingMode

    if name.startswith("pid:"):
        return PID.preset(name.split(":", 1)[1])
    if name == "smc":
        return SlidingMode()
    if name == "backstepping":
        return Backstepping(level="voltage")            # = qc.Backstepping()
    if name == "backstepping-wrench":
        return Backstepping(level="wrench")
    raise ValueError(f"unknown controller {name!r}; choose from {list(_controller_names())}")


def _model(name, ideal, params=None):
    from .model import QuadrotorModel

    if name == "backstepping":
        return QuadrotorModel(params, actuation="voltage")
    return QuadrotorModel(params, ideal_actuators=ideal)


def _actuators(name, ideal):
    return "voltage" if name == "backstepping" else ("ideal" if ideal else "limited")


def _angles(a):
    """``Scenario.tilt``'s angle of ``--angle`` and ``--roll/--pitch/--yaw``: one number,
    or ``(roll, pitch, yaw)`` where an axis is given on its own."""
    axes = (a.roll, a.pitch, a.yaw)
    if all(v is None for v in axes):
        return a.angle
    return tuple(a.angle if v is None else v for v in axes)


def _scenario(a, params=None):
    from .scenarios import Scenario

    try:
        return Scenario.tilt(_angles(a), t_final=a.t_final, params=params)
    except ValueError as exc:  # --angle is checked by argparse; what is left is the horizon
        raise ValueError(f"argument --t-final: {exc}") from None


def _hover_note(params, ideal):
    """A line saying the plant cannot hover within its rotor-speed limit, or ``None``."""
    if ideal or params is None or not params.hover_speed > params.omega_max:
        return None
    return (f"quadctl simulate: note: a {params.mass:g} kg plant needs rotors at "
            f"{params.hover_speed:.4g} rad/s to hover, above its omega_max = "
            f"{params.omega_max:.4g} rad/s: with the limited actuators it cannot hover")


def _read_gains(path):
    """``(controller name, gains dict, the whole file)`` of a gains file."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not JSON: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("gains"), dict):
        raise ValueError(f'{path} must hold a JSON object {{"controller": ..., "gains": '
                         f'{{name: number, ...}}}}')
    name = data.get("controller")
    fmt = data.get("format", "quadctl-gains/1")
    if fmt not in ("quadctl-gains/1", GAINS_FORMAT):
        raise ValueError(f"{path}: 'format' must be quadctl-gains/1 or {GAINS_FORMAT}, "
                         f"got {fmt!r}")
    if fmt == "quadctl-gains/1" and isinstance(name, str):
        name = _FORMAT1_NAMES.get(_norm(name), name)  # format 1's "backstepping": the wrench
    if not isinstance(name, str) or _controller_name(name) not in _controller_names():
        raise ValueError(f"{path}: 'controller' must be one of {list(_controller_names())}, "
                         f"got {name!r}")
    gains = {}
    for k, v in data["gains"].items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{path}: gain {k!r} must be a finite number, got {v!r}")
        gains[k] = float(v)
    return _controller_name(name), gains, data


def _with_gains(ctrl, gains, where):
    valid = ctrl.gains_type.names()
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise ValueError(f"{where}: {type(ctrl).__name__} has no gain(s) {unknown}; "
                         f"its gains are {list(valid)}")
    return ctrl.with_gains(**gains)


def _controller_of_args(a):
    """``(name, controller, gains file data or None)`` of ``--controller`` and ``--gains``:
    the controller of the gains file (which ``--controller``, if given, must match) with the
    file's gains, else ``--controller`` (default ``pid:apso``)."""
    name = a.controller
    file_data = None
    if a.gains is not None:
        fname, gains, file_data = _read_gains(a.gains)
        if name is not None and name != fname:
            raise ValueError(f"--controller {name} does not match the controller of "
                             f"{a.gains} ({fname})")
        name = fname
    name = name or "pid:apso"
    ctrl = _controller(name)
    if file_data is not None:
        ctrl = _with_gains(ctrl, gains, str(a.gains))
    return name, ctrl, file_data


def _gains_file_data(ctrl_name, res, a):
    return {"format": GAINS_FORMAT, "controller": ctrl_name,
            "gains": {k: float(v) for k, v in res.gains.to_dict().items()},
            "tuned": list(res.space.names), "cost": a.cost, "cost_value": float(res.cost),
            "method": res.method, "interrupted": bool(res.interrupted),
            "scenario": {"angle_deg": _angles(a), "t_final": a.t_final},
            "actuators": _actuators(ctrl_name, a.actuators == "ideal"),
            "quadctl": _version()}


def _gains_of(name, ctrl, a, *, source):
    """A gains file's contents for controller ``name`` as ``ctrl`` has them."""
    data = {"format": GAINS_FORMAT, "controller": name,
            "gains": {k: float(v) for k, v in ctrl.gains.to_dict().items()},
            "source": source, "quadctl": _version()}
    if getattr(a, "actuators", None) is not None:
        data["actuators"] = _actuators(name, a.actuators == "ideal")
    return data


def _write_gains(path, data):
    Path(path).write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")


def _write_csv(result, path):
    import csv

    d = result.to_dict()
    names = list(d)
    # flags (saturated rotors) as 0/1, so every column is numeric
    cols = [(d[n].astype(int) if d[n].dtype == bool else d[n]).tolist() for n in names]
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(names)
        w.writerows(zip(*cols))


def _save_figure(fig, path):
    import matplotlib.pyplot as plt  # only to release the pyplot-managed figure

    fig.savefig(path, dpi=110)
    plt.close(fig)


def _say(msg):
    print(msg, file=sys.stderr)


# ----------------------------------------------------------------------------
# commands
# ----------------------------------------------------------------------------
def _cmd_simulate(a):
    from .params import QuadrotorParams

    parser = a.parser
    try:
        name, ctrl, file_data = _controller_of_args(a)
        plant = None if a.mass is None else QuadrotorParams().replace(mass=a.mass)
        model = _model(name, a.actuators == "ideal")
        scenario = _scenario(a, params=plant)
        if a.out is not None:
            from ._files import writable_folder

            out = writable_folder(a.out, "--out")
        if a.plot is not None:
            from ._files import writable_file

            writable_file(a.plot, "--plot")
    except (ValueError, TypeError, OSError) as exc:
        parser.error(str(exc))
    if file_data is not None:
        if file_data.get("interrupted"):
            _say(f"quadctl simulate: note: the gains in {a.gains} are the best found by an "
                 "interrupted tuning")
        acts = file_data.get("actuators")
        mine = _actuators(name, a.actuators == "ideal")
        if isinstance(acts, str) and acts != mine:
            _say(f"quadctl simulate: note: the gains in {a.gains} were tuned with {acts} "
                 f"actuators; simulating with {mine} actuators"
                 + (" (add --actuators ideal)" if acts == "ideal" else ""))
    note = _hover_note(plant, a.actuators == "ideal" or name == "backstepping")
    if note:
        _say(note)
    from .simulation import simulate
    from .tables import compare

    label = name if file_data is None else f"{name}, gains of {Path(a.gains).name}"
    if a.mass is not None:
        label += f", {1000 * a.mass:g} g plant" + (" (known)" if a.mass_known else "")
    # the plant is the scenario's params, what the controller believes is design
    r = simulate(model, ctrl, scenario, label=label, design=plant if a.mass_known else None)
    print(f"{r!r}\n")
    for tab in compare({label: r}).values():
        print(tab.to_markdown())
        print()
    fig = None
    if a.out is not None or a.plot is not None:
        from .plot import plot_response

        fig = plot_response({label: r}, title=f"{label}: {scenario.name}")
    if a.out is not None:
        written = [out / "response.csv", out / "metrics.csv", out / "gains.json",
                   out / "response.png"]
        existed = [p.name for p in written if p.exists()]
        _write_csv(r, written[0])
        compare({label: r}, layout="long").to_csv(written[1], raw=True)  # numbers, every digit
        _write_gains(written[2], _gains_of(name, ctrl, a, source=(
            "preset" if file_data is None else f"gains file {a.gains}")))
        fig.savefig(written[3], dpi=110)
        _say(f"quadctl simulate: wrote {', '.join(str(p) for p in written)}"
             + (f" (replacing the earlier {', '.join(existed)})" if existed else ""))
    if a.plot is not None:
        fig.savefig(a.plot, dpi=110)
        _say(f"quadctl simulate: wrote {a.plot}")
    if fig is not None:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return 0


def _cmd_tune(a):
    from .costs import get_cost
    from .tuning import tune

    parser = a.parser
    try:
        ctrl = _controller(a.controller)
        space = dict(a.gain or ())
        if len(space) != len(a.gain or ()):
            raise ValueError("--gain: each gain may be given once")
        if space:
            unknown = sorted(set(space) - set(ctrl.gains_type.names()))
            if unknown:
                raise ValueError(f"--gain: {type(ctrl).__name__} has no gain(s) {unknown}; its "
                                 f"gains are {list(ctrl.gains_type.names())}")
        elif a.controller.startswith("pid:"):
            from .thesis.study import PID_SPACE  # derivative bounds within RK4's reach at 1 ms

            space = dict(PID_SPACE)
        else:
            space = {n: (v / 10.0, v * 10.0, "log") for n, v in ctrl.gains.to_dict().items()
                     if v > 0}
            if not space:
                raise ValueError("--gain: give the gains to tune "
                                 f"({list(ctrl.gains_type.names())})")
        cost = get_cost(a.cost)
        scenario = _scenario(a)
        model = _model(a.controller, a.actuators == "ideal")
        if a.save is not None:
            from ._files import writable_file

            writable_file(a.save, "--save")
    except (ValueError, TypeError, OSError) as exc:
        parser.error(str(exc))
    try:
        res = tune(ctrl, space, scenario, cost=cost, method=a.method, popsize=a.popsize,
                   maxiter=a.maxiter, rng=a.seed, progress=not a.quiet, model=model,
                   workers=a.jobs)
    except KeyboardInterrupt as exc:  # tune returns what it found; this is before that
        _say(f"quadctl tune: {str(exc) or 'interrupted (Ctrl-C)'}")
        return 130
    print(repr(res))
    print(res.table())
    if a.save is not None:
        _write_gains(a.save, _gains_file_data(a.controller, res, a))
        _say(f"quadctl tune: wrote {'the best-so-far ' if res.interrupted else ''}gains to "
             f"{a.save} (read them with: quadctl simulate --gains {a.save})")
    if res.interrupted:
        _say(f"quadctl tune: INTERRUPTED (Ctrl-C) after {res.n_simulations} simulations: the "
             "gains above are the best so far, not the result of the full run")
        return 130
    return 0


def _cmd_gains(a):
    from .tables import Table

    parser = a.parser
    try:
        name, ctrl, file_data = _controller_of_args(a)
        if a.save is not None:
            from ._files import writable_file

            writable_file(a.save, "--save")
    except (ValueError, TypeError, OSError) as exc:
        parser.error(str(exc))
    gains = ctrl.gains.to_dict()
    source = "preset" if file_data is None else f"gains file {a.gains}"
    print(Table(["gain", "value"], [[k, float(v)] for k, v in gains.items()],
                title=f"{name} ({type(ctrl).__name__}), gains of the {source}").to_markdown())
    if a.save is not None:
        existed = a.save.exists()
        _write_gains(a.save, _gains_of(name, ctrl, a, source=source))
        _say(f"quadctl gains: wrote {a.save}" + (" (replacing it)" if existed else "")
             + f" (read them with: quadctl simulate --gains {a.save})")
    return 0


def _cmd_reproduce(a):
    from .thesis.report import prepare_out, reproduce

    try:
        out = prepare_out(a.out, overwrite=a.overwrite, say=_say)
    except (ValueError, TypeError, OSError) as exc:
        a.parser.error(str(exc))
    study = reproduce(out=out, quick=a.quick, jobs=a.jobs, progress=not a.quiet, seed=a.seed,
                      overwrite=a.overwrite)
    report = Path(study.out) / "report.md"
    if study.interrupted:
        _say(f"quadctl reproduce: INTERRUPTED (Ctrl-C) in {study.interrupted}; the report of "
             f"the sections done so far is in {report}, marked INTERRUPTED")
        return 130
    if study.errors:
        _say("quadctl reproduce: section(s) failed: "
             + "; ".join(f"{n} ({msg})" for n, msg in study.errors)
             + f". The report of the others is in {report}")
        return 1
    print(f"quadctl reproduce: report written to {report}")
    return 0


def _cmd_codegen(a):
    from .ccode import codegen
    from .controllers.position import PositionController

    parser = a.parser
    try:
        name, ctrl, file_data = _controller_of_args(a)
        if a.position:
            ctrl = PositionController(ctrl)
        model = _model(name, False)
        cname = a.name or _norm(name).replace("-", "_")
        from ._files import writable_folder

        out = writable_folder(a.out, "--out")
        code = codegen(ctrl, out, model=model, name=cname, precision=a.precision, dt=a.dt,
                       overwrite=a.overwrite, clamp=a.clamp,
                       output="rotor_speed" if a.rotor_speeds else None)
    except (ValueError, TypeError, OSError) as exc:
        parser.error(str(exc))
    if code.replaced:
        _say(f"quadctl codegen: replaced {', '.join(str(p) for p in code.replaced)}")
    print(f"quadctl codegen: wrote {code.source} and {code.header}: "
          f"int {code.name}_step(x[{code.nx}], xc[{code.nxc}], ref[{code.nref}], "
          f"u[{code.nu}], xc_next[{code.nxc}]), {code.precision} precision, dt = {code.dt:g} s"
          + (", outputs clamped to the actuator limits" if code.clamp else "")
          + (", outputs rotor speeds" if a.rotor_speeds else ""))
    return 0


# ----------------------------------------------------------------------------
# the parser
# ----------------------------------------------------------------------------
# options that several commands share, spelled once
_JOBS = dict(type=_integer(1), default=None,
             help="threads for batch simulations (default: all cores)")
_QUIET = dict(action="store_true", help="no progress output")
_ANGLE = dict(type=_angle, default=15.0,
              help="initial roll, pitch and yaw [deg], |angle| < 90 (--roll, --pitch, --yaw "
                   "set one axis)")
_ACTUATORS = dict(choices=("ideal", "limited"), default="limited",
                  help="rotor speeds within the airframe's limits (limited, as "
                       "qc.QuadrotorModel() in Python) or the wrench applied unclipped (ideal, "
                       "the thesis's simulations); backstepping is the voltage level either way")


def _controller_options(p, names, help=None):
    """``--controller`` (default: the controller of ``--gains``, else pid:apso) and
    ``--gains``."""
    p.add_argument("--controller", type=_controller_name, choices=names, default=None,
                   help=help or "control law (default: pid:apso, or the controller of --gains)")
    p.add_argument("--gains", **_GAINS)


def _tilt_options(p):
    """``--angle`` and the per-axis ``--roll``, ``--pitch``, ``--yaw``."""
    p.add_argument("--angle", **_ANGLE)
    for axis, kind in (("roll", _angle), ("pitch", _angle), ("yaw", _yaw)):
        p.add_argument(f"--{axis}", type=kind, default=None, metavar="DEG",
                       help=f"initial {axis} [deg] (default: --angle)")


def _actuator_options(p):
    """``--actuators ideal|limited`` and its shorthand ``--ideal``."""
    p.add_argument("--actuators", **_ACTUATORS)
    p.add_argument("--ideal", dest="actuators", action="store_const", const="ideal",
                   help="the same as --actuators ideal")
_GAINS = dict(type=Path, default=None, metavar="JSON",
              help="gains file written by 'quadctl tune --save'")


def _command(sub, name, func, **kwargs):
    """The subparser of command ``name``, run by ``func(args)`` (``args.parser`` is the
    subparser, for usage errors found after parsing)."""
    p = sub.add_parser(name, formatter_class=_Formatter, **kwargs)
    p.set_defaults(func=func, parser=p)
    return p


def _parser():
    from .costs import COST_KINDS, COST_NAMES

    names = _controller_names()
    aliases = ", ".join(f"{k} = {v}" for k, v in _ALIASES.items())
    p = argparse.ArgumentParser(
        prog="quadctl", formatter_class=_Formatter,
        description="Quadrotor control toolbox: reproduce the thesis's chapter 5, simulate "
                    "and tune controllers,\nwrite a law as C.  'quadctl COMMAND --help' lists "
                    "a command's options with their defaults.",
        epilog="Exit status: 0 done, 1 a reproduction section failed, 2 bad arguments, "
               "130 interrupted (Ctrl-C).")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="cmd", required=True, metavar="COMMAND")

    r = _command(
        sub, "reproduce", _cmd_reproduce,
        help="re-run the thesis's chapter 5 and write a report",
        description="Re-run the thesis's chapter 5 (PID, backstepping, sliding mode, the "
                    "comparison, the embedded cost) and write report.md, a self-contained "
                    "report.html, tables/*.csv and figures/*.png into --out.\n\n"
                    "--out is checked before any work: it is created if needed and must be "
                    "writable. A folder holding an earlier report (report.md, report.html, "
                    "tables/, figures/) is refused unless --overwrite, which first removes the "
                    "earlier report.md, report.html, tables/*.csv and figures/*.png, so two "
                    "runs never mix.\n\nCtrl-C stops the study: the report of the sections "
                    "done so far is written, marked INTERRUPTED at its top, and the exit "
                    "status is 130. A failed section is listed at the top of the report and "
                    "the exit status is 1.")
    r.add_argument("--out", default="reproduction", help="report folder")
    r.add_argument("--overwrite", action="store_true",
                   help="replace an earlier report in --out (its tables and figures are "
                        "removed first)")
    r.add_argument("--quick", action="store_true", help="coarser tuning budget (CI: < 1 min)")
    r.add_argument("--jobs", **{**_JOBS, "help": "threads for batch simulations, and processes "
                                               "of the reading studies (default: all cores)"})
    r.add_argument("--seed", type=_integer(0), default=2019, help="seed of the PSO/APSO tunings")
    r.add_argument("--quiet", **_QUIET)

    s = _command(
        sub, "simulate", _cmd_simulate,
        help="simulate the thesis's tilt scenario, print step metrics, save CSV/PNG",
        description="Simulate the thesis's tilt scenario (roll, pitch and yaw start at "
                    "--angle and return to 0; altitude climbs from 3 to 4 m) with one "
                    "controller and print its step metrics.\n\n"
                    f"Controller aliases: {aliases}.")
    _controller_options(s, names, help="control law (pid:<preset> = the PID with the "
                        "thesis's Table 5.5 gains; default: pid:apso, or the controller of "
                        "--gains)")
    _tilt_options(s)
    s.add_argument("--t-final", type=_positive, default=10.0, help="horizon [s]")
    s.add_argument("--mass", type=_positive, default=None, metavar="KG",
                   help="mass of the simulated quadrotor [kg] (default: the thesis's 0.65); "
                        "the controller keeps the nominal mass unless --mass-known")
    s.add_argument("--mass-known", action="store_true",
                   help="give the controller the --mass too (its model and gravity "
                        "compensation use it: simulate(..., design=...) in Python)")
    _actuator_options(s)
    s.add_argument("--out", default=None, metavar="DIR",
                   help="write response.csv (every signal over time), metrics.csv (the step "
                        "metrics, as numbers with every digit), gains.json (the gains flown, "
                        "a gains file for --gains) and response.png into DIR (created if "
                        "needed; same-named files are replaced, and the command says so)")
    s.add_argument("--plot", type=_plot_path, default=None, metavar="FILE",
                   help="save the response figure to FILE (.png, .pdf or .svg)")

    t = _command(
        sub, "tune", _cmd_tune,
        help="tune a controller's gains on the tilt scenario; save them as JSON",
        description="Tune a controller's gains on the tilt scenario by minimizing a cost, "
                    "print the gains and save them (--save) for 'quadctl simulate --gains'.\n\n"
                    "Default gains and bounds: for the PID, the study's search space (all "
                    "twelve gains); for the other laws, every positive gain within a factor "
                    "10 of its default, on a log scale.\n\nCtrl-C stops the tuning: the "
                    "best gains so far are printed (and saved with --save, marked "
                    "interrupted), exit status 130.")
    t.add_argument("--controller", type=_controller_name, choices=names, default="pid:apso",
                   help="control law; its default gains are the start and the untuned gains")
    t.add_argument("--gain", type=_gain_bound, action="append", default=None,
                   metavar="NAME=LO:HI[:log]",
                   help="a gain to tune and its bounds (repeat for several; ':log' searches "
                        "log10 of the gain)")
    t.add_argument("--cost", choices=(*COST_NAMES, *COST_KINDS), default="thesis",
                   help="cost: 'thesis' = eq 5.1, 'tracking' = ISE of x, y, z, or an integral "
                        "criterion")
    t.add_argument("--method", default="apso", choices=("apso", "pso", "de"), help="optimizer")
    _tilt_options(t)
    t.add_argument("--t-final", type=_positive, default=10.0, help="horizon of the cost [s]")
    _actuator_options(t)
    t.add_argument("--popsize", type=_integer(2), default=30, help="swarm/population size")
    t.add_argument("--maxiter", type=_integer(1), default=100, help="iterations")
    t.add_argument("--seed", type=_integer(0), default=0, help="random seed")
    t.add_argument("--jobs", **_JOBS)
    t.add_argument("--save", type=Path, default=None, metavar="JSON",
                   help="write the tuned gains to this JSON file")
    t.add_argument("--quiet", **_QUIET)

    g = _command(
        sub, "gains", _cmd_gains,
        help="print a controller's gains (a preset or a gains file); save them as JSON",
        description="Print the gains of a controller as --controller has them by default "
                    "(the thesis's presets), or of a gains file, and write them (--save) as a "
                    "gains file that 'quadctl simulate --gains' and 'quadctl codegen --gains' "
                    "read, to edit by hand or to keep with a paper.\n\n"
                    f"Controller aliases: {aliases}.")
    _controller_options(g, names)
    g.add_argument("--save", type=Path, default=None, metavar="JSON",
                   help="write the gains to this JSON file")

    c = _command(
        sub, "codegen", _cmd_codegen,
        help="write the standalone C source and header of a control law",
        description="Write <name>.c and <name>.h into --out: the law with its gains and "
                    "parameters built in, no CasADi runtime needed. Entry point: int "
                    "<name>_step(x, xc, ref, u, xc_next) (see the header).\n\n"
                    f"Controller aliases: {aliases}.")
    _controller_options(c, names)
    c.add_argument("--position", action="store_true",
                   help="wrap the law in the outer position loop (wrench-level laws only)")
    c.add_argument("--precision", choices=("double", "single"), default="double",
                   help="C type of the numbers")
    c.add_argument("--dt", type=_positive, default=1e-3,
                   help="sample period of the controller-state update [s]")
    c.add_argument("--name", default=None,
                   help="prefix of the files and C symbols (default: from the controller)")
    c.add_argument("--out", default="codegen", metavar="DIR", help="output folder")
    c.add_argument("--clamp", action="store_true",
                   help="keep the outputs within the actuator limits (the rotor speeds' "
                        "range, as the plant applies them)")
    c.add_argument("--rotor-speeds", action="store_true",
                   help="output the four rotor-speed commands [rad/s] of a wrench law "
                        "(clamped to their limits) instead of the wrench")
    c.add_argument("--overwrite", action="store_true",
                   help="replace <name>.c / <name>.h even where quadctl did not write them "
                        "(by default only an earlier codegen's unchanged files are replaced)")
    return p


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"quadctl: warning: {message}", file=sys.stderr)


def main(argv=None) -> int:
    """Entry point of the ``quadctl`` console script.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 done, 1 a section of ``reproduce`` failed, 130
        interrupted.  Bad arguments raise ``SystemExit(2)`` (argparse).
    """
    a = _parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning  # one line per warning, no source line
        try:
            return a.func(a)
        except KeyboardInterrupt:
            _say(f"quadctl {a.cmd}: interrupted (Ctrl-C)")
            return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
