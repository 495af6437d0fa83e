"""Trajectory tracking: speed of a 20 s figure-eight flight per law, quadctl
against the same loop integrated by solve_ivp, and the figure-eight RMSE
table.  Not a test; prints Markdown tables.

The loop: :class:`quadctl.controllers.position.PositionController` around
each of the thesis's laws (``PID.preset("apso")``, ``SlidingMode()``,
``Backstepping(level="wrench")``), ``QuadrotorModel()``, the figure-eight of
2 m x 1 m with an 8 s period from hover (2 s warm-up), 20 s at 1 ms.

(a) the same closed loop written as a Python right-hand side ``f(t, z)``:
    the reference and its four derivatives in closed form with numpy, the
    law and the plant evaluated through their CasADi Functions
    (``Controller.law_function``, built once before timing, and
    ``QuadrotorModel.f``) on numpy arrays, as a user of the symbolic laws
    would drive them, integrated by ``solve_ivp`` (RK45, rtol 1e-6, atol
    1e-9).  This is the same loop (the same law, plant and reference; the
    final positions agree), and not a slowed-down one: a numpy rewrite of
    the position loop with its exact attitude derivatives would evaluate
    the same several hundred scalar operations in Python, where (a) calls
    CasADi's virtual machine once per right-hand side;
(b) ``qc.simulate`` (compiled RK4 at 1 ms; the build is done once, before
    timing: ``backend="c"`` waits for it, where the default ``"auto"`` runs a
    structure's first few flights on CasADi's VM while it is not worth
    building; every timed run says which engine ran, and must be C).

Both rows are measured in the same process, interleaved, ``--rounds`` times
(median and min).  Goal: (b) at least 20x faster than (a) per law.  The
final positions of (a) and (b) are printed as a check that both integrate
the same loop.

The accuracy table (laws whose (a) takes under 5 s; ``--no-accuracy``
skips it): the largest position error over the flight, every 0.1 s, of
(a), of (a*) ``solve_ivp`` DOP853 at rtol 1e-12 (atol 1e-14) and of (b),
against quadctl's RK4 at dt = 0.25 ms, with the time of each run.

``--rmse`` also prints the figure-eight RMSE per axis of each law, with and
without the thesis's disturbance pulses (altitude force at 5 s, roll torque
at 7 s, :mod:`quadctl.thesis.scenarios`), at 650 and 550 g (the controllers
keep believing 650 g), with ideal and with rotor-limited actuators
(``omega_max = REALISTIC_OMEGA_MAX``, thrust-to-weight 2).

Run::

    python benchmarks/bench_tracking.py [--rounds 5] [--rmse] [--laws back]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

import quadctl as qc  # noqa: E402
from quadctl.controllers.base import REF_CHANNELS, RefView  # noqa: E402
from quadctl.controllers.position import PositionController  # noqa: E402
from quadctl.thesis.scenarios import PULSE, REALISTIC_OMEGA_MAX, ROLL_TORQUE, Z_FORCE  # noqa: E402
from quadctl.tracking import tracking_metrics  # noqa: E402
from quadctl.trajectories import figure_eight  # noqa: E402

T_FINAL = 20.0
LAWS = {
    "PID (APSO)": lambda: qc.PID.preset("apso"),
    "sliding mode": lambda: qc.SlidingMode(),
    "backstepping (wrench)": lambda: qc.Backstepping(level="wrench"),
}


def loadavg():
    try:
        return "%.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "n/a"


def reference_numpy(t, W=2.0, H=1.0, P=8.0, tw=2.0, z=1.0):
    """The figure-eight's reference matrix at time t, closed form (numpy only).

    tau(t) = tw I(t/tw) (I the integral of the 7th-order smooth step) for
    t < tw, t - tw/2 after; x = W/2 sin(w tau), y = H/2 sin(2 w tau); the
    derivatives by the chain rule (Faa di Bruno up to the 4th order).
    """
    if t < tw:
        s = t / tw
        tau = tw * s**5 * (7 - 14 * s + 10 * s**2 - 2.5 * s**3)
        d1 = s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3)
        d2 = (140 * s**3 - 420 * s**4 + 420 * s**5 - 140 * s**6) / tw
        d3 = (420 * s**2 - 1680 * s**3 + 2100 * s**4 - 840 * s**5) / tw**2
        d4 = (840 * s - 5040 * s**2 + 8400 * s**3 - 4200 * s**4) / tw**3
    else:
        tau, d1, d2, d3, d4 = t - tw / 2, 1.0, 0.0, 0.0, 0.0
    R = np.zeros((len(REF_CHANNELS), RefView.ORDERS))
    om = 2 * math.pi / P
    for row, amp, k in ((REF_CHANNELS.index("x"), W / 2, om), (REF_CHANNELS.index("y"), H / 2,
                                                               2 * om)):
        th = k * tau
        s0, c0 = math.sin(th), math.cos(th)
        # derivatives of g(tau(t)) = amp sin(k tau): g^(n) of sin is k^n sin(th + n pi/2)
        g1, g2, g3, g4 = amp * k * c0, -amp * k**2 * s0, -amp * k**3 * c0, amp * k**4 * s0
        vals = (amp * s0, g1 * d1, g2 * d1**2 + g1 * d2, g3 * d1**3 + 3 * g2 * d1 * d2 + g1 * d3,
                g4 * d1**4 + 6 * g3 * d1**2 * d2 + g2 * (3 * d2**2 + 4 * d1 * d3) + g1 * d4)
        R[row, :] = vals[:RefView.ORDERS]
    R[REF_CHANNELS.index("z"), 0] = z
    return R


class _OverBudget(Exception):
    pass


def ivp_run(f_law, ctrl, model, tr, budget, method="RK45", rtol=1e-6, atol=1e-9, t_eval=None):
    """Final state of (a), or None if it took longer than ``budget`` seconds.

    ``f_law`` is ``ctrl.law_function(model)``, built once before timing (as
    (b)'s compiled loop is).  With ``t_eval``, the states at those times
    (columns) instead.
    """
    start = time.perf_counter()
    k, p = ctrl.gains.to_vector(), model.params.to_vector()
    d0 = np.zeros(6)
    nx = model.nx
    x0 = np.array(tr.scenario().x0)

    def rhs(t, z):
        if time.perf_counter() - start > budget:
            raise _OverBudget
        x, xc = z[:nx], z[nx:]
        u, xcd = f_law(x, xc, reference_numpy(t), k, p)
        xd = model.f(x, u, p, d0)
        return np.concatenate([np.asarray(xd).ravel(), np.asarray(xcd).ravel()])

    z0 = np.concatenate([x0, np.zeros(ctrl.n_states)])
    try:
        sol = solve_ivp(rhs, (0.0, T_FINAL), z0, method=method, rtol=rtol, atol=atol,
                        t_eval=t_eval)
    except _OverBudget:
        return None
    return sol.y if t_eval is not None else sol.y[:, -1]


GRID = np.linspace(0.0, T_FINAL, 201)
"""Where the accuracy table compares positions: every 0.1 s."""


def _positions(r, every):
    return np.vstack([r["x"][::every], r["y"][::every], r["z"][::every]])


def accuracy(name, f_law, ctrl, model, tr, tb, rb, budget):
    """Rows of the accuracy table for one law: (run, time [s], max position error [m]).

    ``tb`` and ``rb`` are (b)'s median time and its result from the speed rounds.

    The reference is quadctl's RK4 at dt = 0.25 ms (its error 256 times
    smaller than at 1 ms: RK4's global error goes with dt^4), its positions
    every 0.1 s; (a) and (a*) are interpolated there by ``t_eval``.
    """
    ref = _positions(qc.simulate(model, ctrl, tr.scenario(t_final=T_FINAL, dt=2.5e-4)), 400)
    rows = []
    for label, method, rtol, atol in (("(a) solve_ivp RK45, rtol 1e-6", "RK45", 1e-6, 1e-9),
                                      ("(a*) solve_ivp DOP853, rtol 1e-12", "DOP853", 1e-12,
                                       1e-14)):
        t0 = time.perf_counter()
        y = ivp_run(f_law, ctrl, model, tr, budget, method, rtol, atol, t_eval=GRID)
        dt = time.perf_counter() - t0
        err = math.nan if y is None else float(np.abs(y[[8, 10, 6]] - ref).max())
        rows.append((label, dt, err, y is None))
        print(f"  {name}: {label} {dt:.3f} s, error {err:.1e} m", file=sys.stderr)
    rows.append(("(b) quadctl RK4, dt 1 ms", tb, float(np.abs(_positions(rb, 100) - ref).max()),
                 False))
    return rows


def speed(rounds, budget, laws=None, check_accuracy=True):
    tr = figure_eight(2.0, 1.0, 8.0, warmup=2.0, laps=3)
    model = qc.QuadrotorModel()
    sc = tr.scenario(t_final=T_FINAL)
    rows, acc = [], []
    for name, make in LAWS.items():
        if laws and not any(w.lower() in name.lower() for w in laws):
            continue
        ctrl = PositionController(make())
        # the same reference (numpy closed form vs quadctl's AD), a check of (a)
        for t in (0.5, 1.7, 3.0, 11.2):
            Rq = np.zeros_like(reference_numpy(t))
            for o in range(RefView.ORDERS):
                p = tr(t, o)
                Rq[REF_CHANNELS.index("x"), o], Rq[REF_CHANNELS.index("y"), o] = p[0], p[1]
            Rq[REF_CHANNELS.index("z"), 0] = 1.0
            assert np.allclose(Rq, reference_numpy(t), atol=1e-9), (t, Rq, reference_numpy(t))
        qc.simulate(model, ctrl, sc, backend="c")         # build and compile once
        f_law = ctrl.law_function(model)                  # (a)'s law, built once
        ta, tb = [], []
        za = rb = None
        for _ in range(rounds):
            t0 = time.perf_counter()
            za = ivp_run(f_law, ctrl, model, tr, budget)
            ta.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            rb = qc.simulate(model, ctrl, sc)
            tb.append(time.perf_counter() - t0)
            assert rb.backend == "c", f"{name}: (b) ran on {rb.backend!r}, not compiled"
            print(f"  {name}: (a) {ta[-1]:.3f} s  (b) {tb[-1] * 1e3:.2f} ms", file=sys.stderr)
            if za is None:                   # (a) stopped at the budget: a lower bound
                break
        pb = np.array([rb["x"][-1], rb["y"][-1], rb["z"][-1]])
        dp = np.abs(za[[8, 10, 6]] - pb).max() if za is not None else math.nan
        ma, mb = statistics.median(ta), statistics.median(tb)
        rows.append((name, ma, min(ta), mb, min(tb), ma / mb, dp, za is None))
        if check_accuracy and za is not None and ma < 5.0:
            acc.append((name, accuracy(name, f_law, ctrl, model, tr, mb, rb, budget)))
    print(f"\nload average at the end: {loadavg()}\n")
    print("| law | (a) solve_ivp median [s] | (a) min [s] | (b) quadctl median [ms] | "
          "(b) min [ms] | speed-up (median) | goal >= 20x | final position (a)-(b) [m] |")
    print("|---|---|---|---|---|---|---|---|")
    for name, ma, na, mb, nb, ratio, dp, over in rows:
        gt = ">" if over else ""
        print(f"| {name} | {gt}{ma:.3f} | {gt}{na:.3f} | {mb * 1e3:.2f} | {nb * 1e3:.2f} | "
              f"{gt}{ratio:.0f}x | {'met' if ratio >= 20 else 'NOT met'} | "
              f"{'n/a (stopped)' if over else f'{dp:.1e}'} |")
    print(f"\n'>': (a) was stopped after the budget of {budget:g} s (chattering sign "
          "switching makes RK45 take tiny steps), so its time and the speed-up are lower "
          "bounds.")
    if acc:
        print("\nAccuracy: the largest position error over the flight (every 0.1 s) against "
              "quadctl's RK4 at dt = 0.25 ms, for the laws whose (a) takes under 5 s. (a*) is "
              "solve_ivp at a tolerance that brings it near (b)'s accuracy; (b)'s time is its "
              "median above.\n")
        print("| law | run | time [s] | max position error [m] | time / time of (b) |")
        print("|---|---|---|---|---|")
        for name, arows in acc:
            tb = arows[-1][1]
            for label, t, err, over in arows:
                gt = ">" if over else ""
                ratio = "-" if label.startswith("(b)") else f"{gt}{t / tb:.0f}x"
                print(f"| {name} | {label} | {gt}{t:.3f} | "
                      f"{'n/a (stopped)' if over else f'{err:.1e}'} | {ratio} |")


def rmse_table():
    tr = figure_eight(2.0, 1.0, 8.0, warmup=2.0, laps=1)
    print("\n| law | disturbances | mass [g] | actuators | RMSE x [mm] | RMSE y [mm] | "
          "RMSE z [mm] | max 3-D error [mm] | samples with a rotor saturated [%] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, make in LAWS.items():
        ctrl = PositionController(make())
        for dist in (False, True):
            ds = ((qc.Disturbance("fz", Z_FORCE, 5.0, PULSE),
                   qc.Disturbance("tx", ROLL_TORQUE, 7.0, PULSE)) if dist else ())
            for mass in (0.650, 0.550):
                for act in ("ideal", "rotor-limited"):
                    P = qc.QuadrotorParams(mass=mass)
                    if act == "ideal":
                        model = qc.QuadrotorModel(ideal_actuators=True)
                    else:
                        model = qc.QuadrotorModel()
                        P = P.replace(omega_max=float(REALISTIC_OMEGA_MAX))
                    sc = tr.scenario(disturbances=ds, params=P, check=False)
                    r = qc.simulate(model, ctrl, sc)
                    m = tracking_metrics(r)
                    flag = " (diverged)" if r.diverged else ""
                    print(f"| {name} | {'thesis pulses' if dist else 'none'} | "
                          f"{1000 * mass:.0f} | {act} | {1e3 * m.rmse['x']:.3g} | "
                          f"{1e3 * m.rmse['y']:.3g} | {1e3 * m.rmse['z']:.3g} | "
                          f"{1e3 * m.max_error_3d:.3g}{flag} | "
                          f"{100 * r.saturation_fraction:.3g} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--rmse", action="store_true", help="also print the figure-eight RMSE table")
    ap.add_argument("--budget", type=float, default=120.0,
                    help="wall-clock budget [s] of one solve_ivp run")
    ap.add_argument("--no-accuracy", action="store_true",
                    help="skip the accuracy table (one RK45 and one DOP853 run per smooth law)")
    ap.add_argument("--laws", nargs="*", default=None,
                    help="only the laws whose name contains one of these words (e.g. back)")
    args = ap.parse_args(argv)
    print(f"load average at the start: {loadavg()}")
    speed(args.rounds, args.budget, args.laws, not args.no_accuracy)
    if args.rmse:
        rmse_table()


if __name__ == "__main__":
    main()
