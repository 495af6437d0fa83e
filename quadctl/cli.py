"""The ``quadctl`` command (also ``python -m quadctl``).

``quadctl reproduce`` re-runs the thesis's chapter 5 and writes a report;
``quadctl simulate`` runs one scenario and prints its step metrics;
``quadctl tune`` tunes the PID loops and prints the gains.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main"]


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("quadctl")
    except PackageNotFoundError:  # running from a checkout that is not installed
        return "unknown"


def _controller(name):
    from .controllers.backstepping import Backstepping
    from .controllers.pid import PID
    from .controllers.smc import SlidingMode

    if name.startswith("pid"):
        preset = name.split(":", 1)[1] if ":" in name else "apso"
        return PID.preset(preset)
    if name == "smc":
        return SlidingMode()
    if name == "backstepping":
        return Backstepping(level="wrench")
    if name == "backstepping-voltage":
        return Backstepping(level="voltage")
    raise SystemExit(f"quadctl: unknown controller {name!r}")


def _cmd_simulate(a):
    from .model import QuadrotorModel
    from .scenarios import Scenario
    from .simulation import simulate
    from .tables import compare

    ctrl = _controller(a.controller)
    model = QuadrotorModel(actuation="voltage") if a.controller == "backstepping-voltage" \
        else QuadrotorModel(ideal_actuators=a.ideal)
    r = simulate(model, ctrl, Scenario.tilt(a.angle, t_final=a.t_final), label=a.controller)
    print(f"{r!r}\n")
    for tab in compare({a.controller: r}).values():
        print(tab.to_markdown())
        print()
    return 0


def _cmd_tune(a):
    from .controllers.pid import PID
    from .model import QuadrotorModel
    from .scenarios import Scenario
    from .thesis.study import PID_SPACE  # derivative bounds within RK4's reach at 1 ms
    from .tuning import tune

    res = tune(PID(), PID_SPACE, Scenario.tilt(a.angle), method=a.method, popsize=a.popsize,
               maxiter=a.maxiter, rng=a.seed, progress=not a.quiet,
               model=QuadrotorModel(ideal_actuators=True))
    print(repr(res))
    print(res.table())
    return 0


def _cmd_reproduce(a):
    from .thesis.report import reproduce

    reproduce(out=a.out, quick=a.quick, jobs=a.jobs, progress=not a.quiet, seed=a.seed)
    return 0


def main(argv=None) -> int:
    """Entry point of the ``quadctl`` console script."""
    p = argparse.ArgumentParser(prog="quadctl", description="Quadrotor control toolbox.")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="cmd", required=True)

    r = sub.add_parser("reproduce", help="re-run the thesis's chapter 5 and write a report")
    r.add_argument("--out", default="reproduction", help="report folder (default: reproduction)")
    r.add_argument("--quick", action="store_true", help="coarser tuning budget (CI: < 1 min)")
    r.add_argument("--jobs", type=int, default=None, help="threads (default: all cores)")
    r.add_argument("--seed", type=int, default=2019, help="seed of the PSO/APSO tunings")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("simulate", help="simulate the thesis's tilt scenario, print step metrics")
    s.add_argument("--controller", default="pid:apso",
                   help="pid:trial_and_error | pid:pso | pid:apso | smc | backstepping | "
                        "backstepping-voltage")
    s.add_argument("--angle", type=float, default=15.0, help="initial roll/pitch/yaw [deg]")
    s.add_argument("--t-final", type=float, default=10.0)
    s.add_argument("--ideal", action="store_true", help="apply the wrench unclipped")
    s.set_defaults(func=_cmd_simulate)

    t = sub.add_parser("tune", help="tune the four PID loops on the tilt scenario")
    t.add_argument("--method", default="apso", choices=["apso", "pso", "de"])
    t.add_argument("--angle", type=float, default=15.0)
    t.add_argument("--popsize", type=int, default=30)
    t.add_argument("--maxiter", type=int, default=100)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=_cmd_tune)

    a = p.parse_args(argv)
    try:
        return a.func(a)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
