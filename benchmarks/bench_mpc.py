"""The NMPC's step: the real-time iteration in C and in CasADi's VM against full solves.

Not a test; prints one Markdown table.  The problem is the default one:
``qc.NMPC()`` (12 states, horizon 20, 50 Hz, 332 decision variables, the
rotor limits of the default airframe as bounds) on ``qc.QuadrotorModel()``,
tracking the figure-eight (2 m x 1 m, 8 s) at ``t = 3 s`` from a state off
the reference.  The warm start of every row is the previous sample's
solution shifted by one period (what the loop holds).  Rows, all in the
same process:

* (a) the full solve, IPOPT to 1e-12 (exact Hessian), from the warm start
  (the baseline);
* (b) do-mpc's ``make_step`` on the same OCP (the discrete model with the
  same RK4 map, as in ``tests/test_oracle_dompc.py``), if do-mpc is installed;
* (c) the full solve by CasADi's SQP method with qrqp;
* (v) one RTI step (``NMPC.rti_function``) called from Python, CasADi's VM;
* (C) the same step as generated C (``NMPC.export_c``: the Riccati
  recursion, and qrqp in a branch taken when a rotor limit binds), gcc -O2,
  timed by a small C driver over ``--calls`` calls (no Python in the loop);
  (Cs) the same code in a saturating climb, where the qrqp branch runs;
* (Q), (Qs) the same two cases with ``NMPC(riccati=False)`` (qrqp always).

A second table: the closed loop's cost, a 5 s flight of the same NMPC along
the figure-eight at the scenario's 1 ms RK4 steps (250 samples, 5000 steps),
by ``qc.simulate`` (each row timed after a first run that builds, and for
(L2) compiles, the loop):

* (L0) CasADi's VM, the loop as it was built before the law ran only at its
  samples: the RTI inlined into the loop's SX and evaluated at every step
  (both branches of its Riccati/qrqp switch), reproduced here by a subclass
  whose RTI is inlined and the sampled-call wrapper switched off (the
  baseline);
* (L1) CasADi's VM, the loop as built now: one call of the RTI at each
  sample;
* (L2) the same loop compiled (``backend="c"``: CasADi's C of the RTI
  called from quadctl's C of the step).

The goals (benchmarks/README.md): (C) at most 1 ms median (aim: 0.2 ms);
(L1) at most 1/10 of (L0), (L2) at most 1/100 of (L0).

Run::

    python benchmarks/bench_mpc.py [--rounds 30] [--calls 2000] [--cflags '-O2']
                                   [--loop-seconds 5] [--no-loop]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

from _baseline import loadavg  # noqa: E402

DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "nmpc_rti.h"
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
                          return t.tv_sec + 1e-9 * t.tv_nsec; }
static int cmp(const void *a, const void *b) { double x = *(const double *)a,
                                               y = *(const double *)b; return (x > y) - (x < y); }
int main(int argc, char **argv) {
  casadi_int n_arg, n_res, n_iw, n_w;
  nmpc_rti_work(&n_arg, &n_res, &n_iw, &n_w);
  const casadi_real **arg = malloc(sizeof(void *) * n_arg);
  casadi_real **res = malloc(sizeof(void *) * n_res);
  casadi_int *iw = malloc(sizeof(casadi_int) * (n_iw + 1));
  casadi_real *w = malloc(sizeof(casadi_real) * (n_w + 1));
  FILE *f = fopen(argv[1], "r");
  for (int i = 0; i < nmpc_rti_n_in(); i++) {
    const casadi_int *sp = nmpc_rti_sparsity_in(i);
    casadi_int n = sp[0] * sp[1];
    casadi_real *v = malloc(sizeof(casadi_real) * n);
    for (casadi_int j = 0; j < n; j++) if (fscanf(f, "%lf", &v[j]) != 1) return 2;
    arg[i] = v;
  }
  fclose(f);
  for (int i = 0; i < nmpc_rti_n_out(); i++) {
    const casadi_int *sp = nmpc_rti_sparsity_out(i);
    res[i] = malloc(sizeof(casadi_real) * sp[0] * sp[1]);
  }
  int n = atoi(argv[2]);
  double *ts = malloc(sizeof(double) * n);
  for (int r = 0; r < n; r++) {
    double t0 = now();
    if (nmpc_rti(arg, res, iw, w, 0)) return 3;
    ts[r] = now() - t0;
  }
  qsort(ts, n, sizeof(double), cmp);
  printf("%.9g %.9g", ts[n / 2], ts[0]);
  for (int i = 0; i < 4; i++) printf(" %.17g", res[0][i]);
  printf("\n");
  return 0;
}
"""


def _time(fn, rounds):
    ts = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), min(ts)


def _loop_rows(seconds: float):
    """The closed-loop rows (L0), (L1), (L2): ``{key: (label, seconds, final state)}``."""
    import numpy as np

    import quadctl as qc
    from quadctl.simulation import parts

    class EveryStep(qc.NMPC):
        """The NMPC's loop as built before: its RTI inlined into the loop's SX."""

        _inline_rti = True

        def structure_key(self):
            return super().structure_key() + ("inlined",)

    model = qc.QuadrotorModel()
    tr = qc.figure_eight()
    rows = {}
    for key, law, backend, what in (
            ("L0", EveryStep(), "vm", "CasADi VM, the RTI inlined and run at every step "
                                      "(before; baseline)"),
            ("L1", qc.NMPC(), "vm", "CasADi VM, the RTI called at the samples only"),
            ("L2", qc.NMPC(), "c", "compiled C (CasADi's C of the RTI inside quadctl's step)")):
        sc = tr.scenario(t_final=seconds).replace(control=law.digital_loop())
        keep = parts._at_samples
        if key == "L0":
            parts._at_samples = lambda fire, u, xcd: (u, xcd)
        try:
            t0 = time.perf_counter()
            qc.simulate(model, law, sc, backend=backend)         # builds (and compiles)
            first = time.perf_counter() - t0
        finally:
            parts._at_samples = keep
        t0 = time.perf_counter()
        r = qc.simulate(model, law, sc, backend=backend)
        took = time.perf_counter() - t0
        cl = qc.closed_loop(model, law, sc)
        n = cl.traj_roll.n_instructions
        label = (f"({key}) {seconds:g} s flight, {len(r.t) - 1} steps of {sc.dt * 1e3:g} ms, "
                 f"{what}; {n} instructions a step, first run {first:.1f} s")
        rows[key] = (label, took, np.array([r["x"][-1], r["y"][-1], r["z"][-1]]))
        print(f"{label}: {took:.3f} s", file=sys.stderr)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--cflags", default="-O2", help="gcc flags of the generated C (default -O2)")
    ap.add_argument("--loop-seconds", type=float, default=5.0,
                    help="flight time of the closed-loop rows (default 5 s)")
    ap.add_argument("--no-loop", action="store_true", help="skip the closed-loop rows")
    args = ap.parse_args(argv)
    print(f"load average at start: {loadavg()}  ({os.cpu_count()} cores, "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()})")
    import numpy as np

    import quadctl as qc
    from quadctl.controllers.mpc import NX

    model, nmpc = qc.QuadrotorModel(), qc.NMPC()
    tr = qc.figure_eight()
    dt = nmpc.period
    Yprev = nmpc.trajectory_reference(tr, 3.0 - dt)
    x_prev = Yprev[:, 0].copy()
    x_prev[[0, 2, 9, 11]] += [0.05, -0.04, 0.2, -0.1]
    prev = nmpc.solve(model, x_prev, Yprev)
    w0 = nmpc.shift(model, prev.w)                     # the warm start the loop holds
    x0 = prev.X[1] + 0.01 * np.r_[0.1, 0, -0.1, 0, 0, 0, 0, 0.1, 0, -0.1, 0, 0.1]
    Y = nmpc.trajectory_reference(tr, 3.0)
    k, p = nmpc.gains.to_vector(), model.params.to_vector()
    print(f"NMPC: {NX} states, horizon {nmpc.horizon}, {nmpc.rate:g} Hz, {nmpc.n_w} "
          f"decision variables; one RTI step per sample (qrqp)", file=sys.stderr)

    rows = {}
    full = nmpc.solve(model, x0, Y, w0=w0)
    rows["a"] = ("(a) full solve: IPOPT, exact Hessian, tol 1e-12 (baseline)",
                 _time(lambda: nmpc.solve(model, x0, Y, w0=w0), args.rounds), full.u)
    try:
        sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                        os.pardir, "tests"))
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from test_oracle_dompc import _dompc_setup

            solve = _dompc_setup(nmpc, model, x0, Y)
            u_do, _ = solve()
            times = []

            def timed(x):   # make_step alone, from the initial guess (as row (a) from w0)
                t0 = time.perf_counter()
                out = solve.controller.make_step(x)
                times.append(time.perf_counter() - t0)
                return out

            for _ in range(max(3, args.rounds // 5)):
                solve(timed)
        rows["b"] = ("(b) do-mpc make_step, same OCP (IPOPT)",
                     (statistics.median(times), min(times)), u_do)
    except Exception as exc:  # do-mpc missing or failing: say so, keep the rest
        print(f"do-mpc row skipped: {type(exc).__name__}: {exc}", file=sys.stderr)
    sqp = nmpc.solve(model, x0, Y, w0=w0, solver="sqpmethod")
    rows["c"] = ("(c) full solve: CasADi sqpmethod + qrqp",
                 _time(lambda: nmpc.solve(model, x0, Y, w0=w0, solver="sqpmethod"),
                       args.rounds), sqp.u)
    f = nmpc.rti_function(model)
    lam0 = np.zeros(nmpc.n_lam)         # no bound active at the previous sample
    u_vm = np.asarray(f(x0, Y, w0, lam0, k, p)[0]).ravel()
    rows["v"] = ("(v) RTI step, CasADi VM (called from Python)",
                 _time(lambda: f(x0, Y, w0, lam0, k, p), args.rounds * 10), u_vm)
    gcc = shutil.which("gcc")
    if gcc:
        # the saturating case: a 3 m climb and 2 m sideways from hover with heavy position
        # weights, the rotor limits active (the QP solver's branch); weights are inputs
        from quadctl.controllers.mpc import NMPCWeights

        heavy = NMPCWeights(q_z=400.0, q_xy=200.0)
        xs = model.hover_state(z=1.0)[:NX]
        Ys = nmpc.hold_reference(xs)
        Ys[6] += 3.0
        Ys[8] += 2.0
        # the second sample of the climb: warm-started by the first's shifted solution
        # and multipliers (cold: "S0", from hover and no multipliers)
        ws0 = nmpc.initial_guess(model, xs)
        first = nmpc.with_gains(heavy).rti(model, xs, Ys, ws0, shift=True)
        xs1 = first.w[:NX]                  # the predicted state one sample on
        sat = nmpc.with_gains(heavy).rti(model, xs1, Ys, first.w, first.lam)
        hi = model.params.omega_max ** 2 / (model.params.mass * model.params.g
                                           / (4 * model.params.Kf))
        assert sat.V.max() > hi - 1e-9, "the saturating case must reach the limits"
        kh = heavy.to_vector()
        cases = {"C": (x0, Y, w0, lam0, k), "S": (xs1, Ys, first.w, first.lam, kh),
                 "S0": (xs, Ys, ws0, np.zeros(nmpc.n_lam), kh)}
        for key, law, what in (("C", nmpc, "Riccati, qrqp when a limit binds"),
                               ("Q", qc.NMPC(riccati=False), "qrqp always")):
            with tempfile.TemporaryDirectory() as tmp:
                out = law.export_c(model, tmp)
                d = Path(tmp)
                (d / "driver.c").write_text(DRIVER)
                t0 = time.perf_counter()
                subprocess.run([gcc, *args.cflags.split(), "-o", str(d / "drv"),
                                str(d / "driver.c"), str(out["c"]), f"-I{d}", "-lm"], check=True)
                build = time.perf_counter() - t0
                for case, (xc_, Yc, wc, lc, kc) in cases.items():
                    np.savetxt(d / "in.txt", np.concatenate([xc_, Yc.ravel(order="F"), wc, lc,
                                                             kc, p]), fmt="%.17g")
                    lines = subprocess.run([str(d / "drv"), str(d / "in.txt"), str(args.calls)],
                                           check=True, capture_output=True,
                                           text=True).stdout.split()
                    u_c = np.array([float(v) for v in lines[2:6]])
                    tag = {"C": "", "S": "s", "S0": "s0"}[case]
                    note = {"C": "", "S": ", rotor limits active, warm multipliers",
                            "S0": ", rotor limits active, cold (no multipliers)"}[case]
                    label = (f"({key}{tag}) RTI step, generated C ({what}), gcc {args.cflags} "
                             f"({build:.0f} s to build), C driver, {args.calls} calls{note}")
                    rows[key + tag] = (label, (float(lines[0]), float(lines[1])), u_c)
        if not np.allclose(rows["Cs"][2], rows["Qs"][2], atol=1e-9):
            print("WARNING: the two C steps differ in the saturating case", file=sys.stderr)
    base = rows["a"][1][0]
    print()
    print("| row | median | min | vs (a) | first input U1..U4 |")
    print("|---|---|---|---|---|")
    for label, (med, mn), u in rows.values():
        print(f"| {label} | {med * 1e3:.3f} ms | {mn * 1e3:.3f} ms | {med / base:.4f} | "
              f"{', '.join(f'{v:.6f}' for v in u)} |")
    print()
    if "b" in rows:
        print(f"do-mpc / quadctl full solve: {rows['b'][1][0] / base:.2f}x; |u_do-mpc - u| = "
              f"{np.abs(rows['b'][2] - rows['a'][2]).max():.1e}")
    print(f"RTI step vs the converged optimum: |u_rti - u_full| = "
          f"{np.abs(rows['v'][2] - rows['a'][2]).max():.1e} N")
    if "C" in rows:
        med = rows["C"][1][0]
        print(f"goal (C) <= 1 ms median: {'met' if med <= 1e-3 else 'NOT met'} "
              f"({med * 1e3:.3f} ms; aim 0.2 ms); C and VM agree to "
              f"{np.abs(rows['C'][2] - rows['v'][2]).max():.1e}")
    if not args.no_loop:
        loop = _loop_rows(args.loop_seconds)
        base = loop["L0"][1]
        print()
        print("| row | time | vs (L0) | final x, y, z [m] |")
        print("|---|---|---|---|")
        for label, took, xyz in loop.values():
            print(f"| {label} | {took:.3f} s | {took / base:.4f} | "
                  f"{', '.join(f'{v:.6f}' for v in xyz)} |")
        print()
        r1, r2 = loop["L1"][1] / base, loop["L2"][1] / base
        print(f"goal (L1) <= 1/10 of (L0): {'met' if r1 <= 0.1 else 'NOT met'} ({r1:.4f}); "
              f"goal (L2) <= 1/100 of (L0): {'met' if r2 <= 0.01 else 'NOT met'} ({r2:.4f}); "
              f"|(L2) - (L1)| final position {np.abs(loop['L2'][2] - loop['L1'][2]).max():.1e}, "
              f"|(L1) - (L0)| {np.abs(loop['L1'][2] - loop['L0'][2]).max():.1e}")
    print(f"load average at end: {loadavg()}")


if __name__ == "__main__":
    main()
