"""Closed-loop simulation speed: quadctl's compiled C loop vs numpy + solve_ivp
and python-control.  Not a test; prints one Markdown table.

The closed loop (the goals in benchmarks/README.md): Table 5.5 APSO gains
(``qc.PID.preset("apso", loop_output="wrench")``), the thesis's model (``quadctl.thesis.thesis_model()``:
the equations the numpy baseline writes), ``qc.Scenario.tilt(15)``, 10 s at
1 ms; row (e) is the same loop on quadctl's default model
(``qc.QuadrotorModel()``: exact rigid-body dynamics integrated in a quaternion, rotors limited to a
thrust-to-weight ratio of 2).  Every row is measured in the same process, interleaved: each
round runs every row once (``(b)`` and the VM row ``--inner`` times), rounds
are repeated ``--rounds`` times and the table gives the median and the min.
The machine is shared (2 cores, other people's tests), so the load average
at start and end is printed: read the ratios, and the min, rather than the
absolute numbers when the load is high.

Run::

    python benchmarks/bench_simulate.py [--rounds 15] [--inner 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

import _baseline as B  # noqa: E402

BATCH = 30
WORKERS = 2


def loadavg():
    try:
        return "%.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "n/a"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--inner", type=int, default=5, help="calls of (b) and VM per round")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    print(f"load average at start: {loadavg()}  ({os.cpu_count()} cores, "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()})")

    # -- one-off costs: cold compile into a fresh disk cache ---------------------
    cold = tempfile.TemporaryDirectory(prefix="quadctl_cache_")
    old_cache = os.environ.get("QUADCTL_CACHE")
    os.environ["QUADCTL_CACHE"] = cold.name
    import quadctl as qc

    qsim = sys.modules["quadctl.simulation.closedloop"]  # the closed-loop cache lives here

    from quadctl.thesis.scenarios import thesis_model

    model, pid, sc = thesis_model(), qc.PID.preset("apso", loop_output="wrench"), qc.Scenario.tilt(15)
    default_model = qc.QuadrotorModel()
    # quadctl compiles each rolled loop on first use (trajectory: simulate;
    # cost-only: evaluate_cost), so time both first calls; backend="c" waits
    # for the compiled loop (with "auto", a first small run goes to CasADi's
    # VM while it builds: benchmarks/bench_startup.py measures that)
    t = time.perf_counter()
    r_b = qc.simulate(model, pid, sc, backend="c")
    t_cold_traj = time.perf_counter() - t
    t = time.perf_counter()
    qc.evaluate_cost(model, pid, sc, backend="c")
    t_cold_final = time.perf_counter() - t
    backend = qc.closed_loop(model, pid, sc).backend
    n_so = len([f for f in os.listdir(cold.name) if f.endswith(".so")])
    # warm disk cache: rebuild the closed loop in this process (clears quadctl's
    # private in-process cache; the .so files are found on disk)
    qsim._CACHE.clear()
    t = time.perf_counter()
    qc.simulate(model, pid, sc, backend="c")
    qc.evaluate_cost(model, pid, sc, backend="c")
    t_warm = time.perf_counter() - t
    if old_cache is None:
        del os.environ["QUADCTL_CACHE"]
    else:
        os.environ["QUADCTL_CACHE"] = old_cache
    t = time.perf_counter()
    r_vm = qc.simulate(model, pid, sc, backend="vm")
    t_vm_build = time.perf_counter() - t
    qc.simulate(default_model, pid, sc, backend="c")      # compile row (e)'s loop

    chk = B.check_against_quadctl()

    # -- inputs -------------------------------------------------------------------
    rng = np.random.default_rng(0)
    g0 = pid.gains.to_vector()
    G = g0 * rng.uniform(0.9, 1.1, size=(BATCH, g0.size))
    G[0] = g0  # run 0 of the batches is the reference closed loop
    nl = B.make_nlsys(B.APSO_GAINS)
    # warm-ups (thread maps are built on first use)
    qc.simulate_batch(model, pid, sc, gains=G, workers=WORKERS)
    qc.evaluate_cost(model, pid, sc, gains=G, workers=WORKERS)
    qc.simulate_batch(model, pid, sc, gains=G, workers=1)
    qc.evaluate_cost(model, pid, sc, gains=G, workers=1)
    B.simulate_nlsys(nl)

    rows = {
        "a": ("(a) numpy rhs + `solve_ivp` RK45 (rtol 1e-6, atol 1e-6), `t_eval` every 1 ms", 1,
              lambda: B.simulate_ivp(B.APSO_GAINS)),
        "a2": ("(a2) python-control `nlsys` + `input_output_response` (RK45, rtol 1e-6, "
               "1 ms `timepts`)", 1, lambda: B.simulate_nlsys(nl)),
        "b": ("(b) `qc.simulate`, compiled C, RK4 1 ms", 1,
              lambda: qc.simulate(model, pid, sc)),
        "c": (f"(c) `qc.simulate_batch` of {BATCH}, workers={WORKERS}", BATCH,
              lambda: qc.simulate_batch(model, pid, sc, gains=G, workers=WORKERS)),
        "d": (f"(d) `qc.evaluate_cost` batch of {BATCH} (costs only), workers={WORKERS}", BATCH,
              lambda: qc.evaluate_cost(model, pid, sc, gains=G, workers=WORKERS)),
        "c1": (f"(c1) `qc.simulate_batch` of {BATCH}, workers=1 (diagnostic)", BATCH,
               lambda: qc.simulate_batch(model, pid, sc, gains=G, workers=1)),
        "d1": (f"(d1) `qc.evaluate_cost` batch of {BATCH}, workers=1 (diagnostic)", BATCH,
               lambda: qc.evaluate_cost(model, pid, sc, gains=G, workers=1)),
        "vm": ("`qc.simulate(backend=\"vm\")`, CasADi VM (reference)", 1,
               lambda: qc.simulate(model, pid, sc, backend="vm")),
        "e": ("(e) `qc.simulate` on the default model (exact dynamics, quaternion, limited rotors), "
              "compiled C", 1, lambda: qc.simulate(default_model, pid, sc)),
    }
    times = {k: [] for k in rows}
    last = {}
    for _ in range(args.rounds):
        for k, (_, per, fn) in rows.items():
            for _ in range(args.inner if k in ("b", "vm", "e") else 1):
                t = time.perf_counter()
                last[k] = fn()
                times[k].append((time.perf_counter() - t) / per * 1e3)

    # -- agreement with (b) ----------------------------------------------------------
    xb = np.column_stack([r_b.x, r_b.xc])
    dev = {
        "a": np.max(np.abs(last["a"].y[:16].T - xb)),
        "a2": np.max(np.abs(last["a2"].states[:16].T - xb)),
        "b": 0.0,
        "c": np.max(np.abs(np.column_stack([last["c"][0].x, last["c"][0].xc]) - xb)),
        "c1": np.max(np.abs(np.column_stack([last["c1"][0].x, last["c1"][0].xc]) - xb)),
        "d": abs(last["d"].cost[0] - r_b.cost),
        "d1": abs(last["d1"].cost[0] - r_b.cost),
        "vm": np.max(np.abs(np.column_stack([r_vm.x, r_vm.xc]) - xb)),
        "e": np.max(np.abs(np.column_stack([last["e"].x, last["e"].xc]) - xb)),
    }
    med = {k: statistics.median(v) for k, v in times.items()}
    mn = {k: min(v) for k, v in times.items()}

    print()
    print(f"Closed-loop simulation, 10 s at 1 ms (10 001 samples), PID Table 5.5 APSO gains, "
          f"tilt 15 deg; {args.rounds} interleaved rounds ((b), VM: {args.inner} calls per "
          f"round); batch rows: wall time of the call / {BATCH}.")
    print()
    print("| run | ms per simulation, median | min | ratio to (a) | ratio to (a2) "
          "| max abs diff vs (b) |")
    print("|---|---:|---:|---:|---:|---:|")
    for k, (label, _, _) in rows.items():
        dv = "-" if k == "b" else (f"{dev[k]:.1e} (cost)" if k.startswith("d")
                                    else f"{dev[k]:.1e}")
        print(f"| {label} | {med[k]:.2f} | {mn[k]:.2f} | {med[k] / med['a']:.3f} "
              f"| {med[k] / med['a2']:.4f} | {dv} |")
    print()
    print(f"One-off costs of quadctl (not in the table), cold disk cache: first `qc.simulate` "
          f"(build the CasADi closed loop + generate C + compile the trajectory loop) "
          f"{t_cold_traj:.2f} s, then first `qc.evaluate_cost` (compile the cost-only loop) "
          f"{t_cold_final:.2f} s; backend={backend!r}, {n_so} .so files compiled. Rebuilding "
          f"both in a fresh in-process cache with the .so files on disk: {t_warm:.2f} s. "
          f"Building the VM loop: {t_vm_build:.2f} s.")
    print("(a) and (a2) integrate the continuous closed loop adaptively and sample it at 1 ms "
          "(`t_eval`, no dense output); (b)-(d) are fixed-step RK4 at 1 ms, so the 'diff' "
          "column mixes RK45 tolerance and RK4 step error (see the baseline check above: "
          f"{chk['rk4_vs_qc']:.0e} between numpy RK4 and quadctl RK4).")
    ok_b = med["b"] <= med["a"] / 10
    ok_c = med["c"] <= med["b"] / 2
    ok_d = med["d"] <= med["b"] / 2
    print()
    print("Targets (benchmarks/README.md):")
    print(f"- (b) <= 1/10 of (a): (b)/(a) = {med['b'] / med['a']:.3f} -> "
          f"{'MET' if ok_b else 'NOT MET'}")
    print(f"- (c) <= 1/2 of (b) per simulation: (c)/(b) = {med['c'] / med['b']:.2f} -> "
          f"{'MET' if ok_c else 'NOT MET'}  (costs only, (d)/(b) = {med['d'] / med['b']:.2f} -> "
          f"{'met' if ok_d else 'not met'})")
    print(f"- (b) about 2 ms on one core: median {med['b']:.2f} ms, min {mn['b']:.2f} ms -> "
          f"{'MET' if mn['b'] <= 2.5 else 'NOT MET'}")
    print(f"- (e) the default exact model <= 1.5 x the thesis model (b): (e)/(b) = "
          f"{med['e'] / med['b']:.2f} -> {'MET' if med['e'] <= 1.5 * med['b'] else 'NOT MET'} "
          f"(its diff column is the physics: exact dynamics and saturated rotors, "
          f"{last['e'].saturation_fraction:.1%} of its samples saturated)")
    print()
    print(f"load average at end: {loadavg()}; total {time.perf_counter() - t_start:.0f} s")
    cold.cleanup()


if __name__ == "__main__":
    main()
