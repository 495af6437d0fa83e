"""PID tuning speed and quality: quadctl's compiled PSO/APSO vs pyswarms with a
numpy + solve_ivp fitness.  Not a test; prints Markdown tables.

The problem (the goals in benchmarks/README.md): the four PID loops, 12 gains,
each in (0.01, 100) on a linear scale, swarm of 30, budget 3000 closed-loop
simulations (pyswarms ``iters=100``; quadctl ``maxiter=99``: initial swarm +
99 moves), 10 s horizon at 1 ms, eq 5.1 integrated, ``Scenario.tilt(15)``.

* (a) pyswarms ``GlobalBestPSO`` (documented settings c1=0.5, c2=0.3, w=0.9)
  with one ``solve_ivp`` RK45 (rtol 1e-6) run per particle.  A full run takes
  over an hour here, so only the first ``--pyswarms-iters`` iterations are run
  and the time is extrapolated linearly to 100; the table says so.  Also once
  with ``n_processes=2`` (both cores), 1 iteration, extrapolated likewise.
* (b) ``qc.tune(..., method="pso")``, (c) ``qc.tune(..., method="apso")`` (the
  default ``variant="adaptive"``), (c2) APSO ``variant="thesis"`` (eq 4.5),
  (d) ``method="de"``, ``workers=2`` threads; wall time of the whole ``tune``
  call (compiled loop already warm).  Repeated with seeds 0, 1, ... interleaved
  with the pyswarms runs; median and min.  Every quadctl run uses ``tune``'s
  default ``integrator_check="reject"``; the last columns give the RK4 ratio
  of the returned gains (``TuningResult.integrator``, valid <= 0.9) and their
  fastest rate-loop pole x 1 ms at hover, and one more row shows what
  ``integrator_check="off"`` returns (seed 0).  (c4) is (c) with
  ``early_stop=False`` (every simulation to the end), run right after (c)
  with the same seed: the ratio of the two is the early stop's gain, and
  the gains must be the same bit for bit.  Every quadctl row also gives the
  CPU time of the call (``time.process_time``: every thread), which the
  machine's load does not inflate as it does the wall time.

Then a cost check (quadctl's in-loop RK4 cost vs an independent numpy RK4 at
1 ms and vs solve_ivp at rtol 1e-8) and the optimizer-quality table (APSO vs
PSO vs DE at equal budgets, median over as many seeds as fit in
``--quality-budget`` seconds, the timing runs included).

Run::

    python benchmarks/bench_tuning.py [--pyswarms-iters 2] [--quality-budget 180]
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

import _baseline as B  # noqa: E402
import quadctl as qc  # noqa: E402
from quadctl.thesis.scenarios import thesis_model  # noqa: E402

THESIS = thesis_model()
"""The baseline's equations (the thesis's model, ideal rotors): what every row tunes."""

POP, ITERS, LO, HI, WORKERS = 30, 100, 0.01, 100.0, 2
SPACE = {n: (LO, HI) for n in B.GAIN_NAMES}
RK4_LIMIT = 2.785  # |h lambda| on the negative real axis where classic RK4 becomes unstable


def loadavg():
    try:
        return "%.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "n/a"


def log(msg):
    sys.stderr.write(f"[{time.strftime('%H:%M:%S')} load {loadavg()}] {msg}\n")
    sys.stderr.flush()


def run_pyswarms(iters, seed, n_processes=None):
    """pyswarms GlobalBestPSO for ``iters`` iterations; returns (wall, per-iteration
    times, best cost)."""
    from pyswarms.single import GlobalBestPSO

    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    np.random.seed(seed)  # pyswarms only offers numpy's global state
    opt = GlobalBestPSO(n_particles=POP, dimensions=len(B.GAIN_NAMES),
                        options=dict(c1=0.5, c2=0.3, w=0.9),
                        bounds=(np.full(12, LO), np.full(12, HI)))
    stamps = []
    if n_processes:
        fit = B.pyswarms_fitness  # picklable; pyswarms splits the swarm over the pool
    else:
        def fit(X):
            t = time.perf_counter()
            out = B.pyswarms_fitness(X)
            stamps.append(time.perf_counter() - t)
            return out
    t = time.perf_counter()
    best, _ = opt.optimize(fit, iters=iters, n_processes=n_processes, verbose=False)
    wall = time.perf_counter() - t
    return wall, stamps, float(best)


VARIANTS = {"pso": ("pso", {}), "apso": ("apso", {}),
            "apso_thesis": ("apso", {"variant": "thesis"}), "de": ("de", {})}


CPU = {}  # id(result) -> CPU time of its tune call (process_time: every thread)


def run_qc(method, seed, workers=WORKERS, **kw):
    import warnings

    name, opts = VARIANTS[method]
    t, c = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # gains on bounds: expected here
        res = qc.tune(qc.PID(loop_output="wrench"), SPACE, qc.Scenario.tilt(15), "thesis", name, popsize=POP,
                      maxiter=ITERS - 1, rng=seed, workers=workers, model=THESIS, **opts, **kw)
    CPU[id(res)] = time.process_time() - c
    return time.perf_counter() - t, res


def fast_rate_pole_dt(g, dt=1e-3):
    """max |lambda| dt of the roll/pitch/yaw loops linearized at hover
    (I s^3 + a kd s^2 + a kp s + a ki, a = l for roll/pitch, 1 for yaw)."""
    P = B.PARAMS
    out = 0.0
    for (kp, ki, kd), I, a in ((g[0:3], P["Ixx"], P["arm_length"]),
                               (g[3:6], P["Iyy"], P["arm_length"]), (g[6:9], P["Izz"], 1.0)):
        out = max(out, np.max(np.abs(np.roots([I, a * kd, a * kp, a * ki]))) * dt)
    return out


def rel(a, b):
    if math.isinf(a) and math.isinf(b):
        return 0.0
    return abs(a - b) / abs(b)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pyswarms-iters", type=int, default=2)
    ap.add_argument("--qc-repeats", type=int, default=2)
    ap.add_argument("--quality-budget", type=float, default=180.0,
                    help="seconds for the optimizer-quality runs (timing runs included)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    print(f"load average at start: {loadavg()}  ({os.cpu_count()} cores)")
    B.check_against_quadctl()
    # warm the compiled loops (one-off build and compile): the general cost roll, and
    # a one-iteration tune for everything a tuning builds once per process (the
    # specialized roll, the integrator check's Jacobian, the final simulation)
    t = time.perf_counter()
    qc.evaluate_cost(THESIS, qc.PID(loop_output="wrench"), qc.Scenario.tilt(15),
                     gains=np.tile(B.APSO_GAINS, (POP, 1)), workers=WORKERS)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # gains on bounds
        qc.tune(qc.PID(loop_output="wrench"), SPACE, qc.Scenario.tilt(15), "thesis", "pso", popsize=POP,
                maxiter=1, rng=0, workers=WORKERS, validate=False, model=THESIS)
    t_warm = time.perf_counter() - t

    # -- timing, interleaved ---------------------------------------------------------
    qc_runs = {m: [] for m in VARIANTS}   # (wall, result) by seed index
    no_stop = []                          # (c) without early stop, alternating with (c)
    ps = {}
    for r in range(args.qc_repeats):
        for m in ("pso", "apso", "apso_thesis", "de"):
            log(f"qc.tune {m} seed {r}")
            qc_runs[m].append(run_qc(m, r))
            if m == "apso":
                log(f"qc.tune apso seed {r}, early_stop=False")
                no_stop.append(run_qc("apso", r, early_stop=False))
        if r == 0:
            log(f"pyswarms serial, {args.pyswarms_iters} iterations")
            ps["serial"] = run_pyswarms(args.pyswarms_iters, 0)
        elif r == 1:
            log("pyswarms n_processes=2, 1 iteration")
            ps["procs"] = run_pyswarms(1, 0, n_processes=2)
    log("qc.tune apso seed 0, workers=1")
    w1_wall, w1_res = run_qc("apso", 0, workers=1)
    log("qc.tune apso seed 0, integrator_check='off'")
    off_wall, off_res = run_qc("apso", 0, integrator_check="off")
    if "procs" not in ps:
        ps["procs"] = run_pyswarms(1, 0, n_processes=2)

    a_wall, a_stamps, a_best = ps["serial"]
    a_ext = a_wall / args.pyswarms_iters * ITERS
    p_wall, _, p_best = ps["procs"]
    p_ext = p_wall * ITERS
    wall = {m: [w for w, _ in v] for m, v in qc_runs.items()}
    med = {m: statistics.median(v) for m, v in wall.items() if v}
    cost0 = {m: v[0][1].cost for m, v in qc_runs.items() if v}

    print()
    print(f"PID tuning, 12 gains in ({LO:g}, {HI:g}), {POP} particles, 3000 closed-loop "
          f"simulations (10 s at 1 ms, eq 5.1 integrated), tilt 15 deg. quadctl rows: "
          f"median (min) of {args.qc_repeats} runs, seeds 0..{args.qc_repeats - 1}, "
          f"interleaved with the pyswarms runs; best cost of seed 0.")
    print()
    def rk4_cols(res):
        g = res.gains.to_vector()
        hl = fast_rate_pole_dt(g)
        return (f"{res.integrator['rho']:.3f}{'' if res.integrator['valid'] else ' (OUTSIDE)'} "
                f"| {hl:.2f}{' (RK4-unstable)' if hl > RK4_LIMIT else ''}")

    def cpu(runs):
        return statistics.median(CPU[id(res)] for _, res in runs)

    print("| run | wall time [s] | CPU time [s] | best cost | ratio to (a) | RK4 ratio (<= 0.9) "
          "| max h abs(lambda) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    print(f"| (a) pyswarms `GlobalBestPSO` + numpy/`solve_ivp` fitness, serial: **EXTRAPOLATED** "
          f"to 100 iterations from {args.pyswarms_iters} measured iterations "
          f"({a_wall:.1f} s; per iteration {', '.join(f'{s:.1f}' for s in a_stamps)} s) "
          f"| {a_ext:.0f} | - | {a_best:.5g} (after {args.pyswarms_iters} iterations) "
          f"| 1 | - | - |")
    print(f"| (a') the same with `n_processes=2`: **EXTRAPOLATED** from 1 measured iteration "
          f"({p_wall:.1f} s) | {p_ext:.0f} | - | {p_best:.5g} (after 1 iteration) "
          f"| {p_ext / a_ext:.3f} | - | - |")
    for k, m, label in (("b", "pso", "quadctl PSO, `qc.tune(method=\"pso\")`"),
                        ("c", "apso", "quadctl APSO, `qc.tune(method=\"apso\")` (adaptive)"),
                        ("c2", "apso_thesis", "quadctl APSO eq 4.5, `variant=\"thesis\"`"),
                        ("d", "de", "quadctl DE, `qc.tune(method=\"de\")`")):
        print(f"| ({k}) {label}, workers={WORKERS} | {med[m]:.2f} ({min(wall[m]):.2f}) "
              f"| {cpu(qc_runs[m][:args.qc_repeats]):.2f} "
              f"| {cost0[m]:.5g} | {med[m] / a_ext:.5f} ({a_ext / med[m]:.0f}x faster) "
              f"| {rk4_cols(qc_runs[m][0][1])} |")
    ns_wall = [w for w, _ in no_stop]
    print(f"| (c4) quadctl APSO as (c), `early_stop=False` (every simulation to the end; "
          f"alternating with (c)) | {statistics.median(ns_wall):.2f} ({min(ns_wall):.2f}) "
          f"| {cpu(no_stop):.2f} | {no_stop[0][1].cost:.5g} | "
          f"{statistics.median(ns_wall) / a_ext:.5f} | {rk4_cols(no_stop[0][1])} |")
    print(f"| (c1) quadctl APSO, workers=1 (diagnostic, seed 0) | {w1_wall:.2f} | "
          f"{CPU[id(w1_res)]:.2f} | "
          f"{w1_res.cost:.5g} | {w1_wall / a_ext:.5f} ({a_ext / w1_wall:.0f}x faster) "
          f"| {rk4_cols(w1_res)} |")
    print(f"| (c3) quadctl APSO, `integrator_check=\"off\"` (seed 0; the cost rewards "
          f"integration error) | {off_wall:.2f} | {CPU[id(off_res)]:.2f} | {off_res.cost:.5g} | "
          f"{off_wall / a_ext:.5f} | {rk4_cols(off_res)} |")
    print()
    same = all(np.array_equal(a.gains.to_vector(), b.gains.to_vector()) and a.cost == b.cost
               for (_, a), (_, b) in zip(qc_runs["apso"], no_stop))
    c_on, c_off = cpu(qc_runs["apso"][:args.qc_repeats]), cpu(no_stop)
    print(f"Early stop (c) vs (c4), same seeds, alternating: CPU {c_off:.2f} -> {c_on:.2f} s "
          f"({c_off / c_on:.2f}x), wall {statistics.median(ns_wall):.2f} -> {med['apso']:.2f} s "
          f"({statistics.median(ns_wall) / med['apso']:.2f}x); the same gains and cost bit for "
          f"bit: {'YES' if same else 'NO'}.  Wall times are those of a shared machine (load "
          f"average above); CPU time counts every thread of the process.")
    print()
    ok_t, ok_r = med["apso"] <= 3.0, a_ext / med["apso"] >= 25
    print(f"Target (2 cores): (c) <= 3 s wall: {med['apso']:.2f} s -> "
          f"{'MET' if ok_t else 'NOT MET'} (CPU {c_on:.2f} s, i.e. {c_on / 2:.2f} s of wall if "
          f"both cores were free and the work split evenly); (c) >= 25x faster than (a): "
          f"{a_ext / med['apso']:.0f}x -> {'MET' if ok_r else 'NOT MET'}. "
          f"(One-off compile/warm-up of the cost loop before timing: {t_warm:.2f} s.)")

    # -- optimizer quality (reuses the timing runs) ----------------------------------
    spent = sum(sum(wall[m]) for m in VARIANTS)
    n = args.qc_repeats
    per_seed = sum(med[m] for m in VARIANTS)
    while spent + per_seed <= args.quality_budget:
        for m in VARIANTS:
            log(f"qc.tune {m} seed {n}")
            qc_runs[m].append(run_qc(m, n))
            spent += qc_runs[m][-1][0]
        n += 1

    # -- cost check ---------------------------------------------------------------------
    log("cost check")
    sets = [(f"Table 5.5 {p}", qc.PIDGains.preset(p).to_vector())
            for p in ("trial_and_error", "pso", "apso")]
    sets += [(f"tuned {m} (seed 0)", qc_runs[m][0][1].gains.to_vector()) for m in VARIANTS]
    sets += [("tuned apso, integrator_check='off' (seed 0)", off_res.gains.to_vector())]
    G = np.array([g for _, g in sets])
    c_qc = qc.evaluate_cost(THESIS, qc.PID(loop_output="wrench"), qc.Scenario.tilt(15), gains=G,
                            workers=WORKERS).cost
    print()
    print("Cost check: quadctl's in-loop RK4 cost vs the numpy baseline integrated "
          "independently (fixed-step RK4 at 1 ms, eq 5.1 as an extra state) and vs "
          f"`solve_ivp` RK45 rtol 1e-8 (the continuous-time cost). Last column: fastest "
          f"rate-loop pole x 1 ms at hover (classic RK4 is unstable beyond {RK4_LIMIT}).")
    print()
    print("| gains | quadctl | numpy RK4 1 ms | rel. diff | solve_ivp rtol 1e-8 | rel. diff "
          "| max h abs(lambda) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    worst = 0.0
    for (name, g), cq in zip(sets, c_qc):
        cr = B.cost_rk4(g)
        ci = B.cost_ivp(g, rtol=1e-8, atol=1e-10)
        d = rel(cq, cr)
        worst = max(worst, d)
        hl = fast_rate_pole_dt(g)
        print(f"| {name} | {cq:.7g} | {cr:.7g} | {d:.1e} | {ci:.7g} | {rel(cq, ci):.1e} "
              f"| {hl:.2f}{' (RK4-unstable)' if hl > RK4_LIMIT else ''} |")
    print()
    print(f"quadctl vs numpy RK4 within 1e-4 relative for every row: "
          f"{'YES' if worst < 1e-4 else 'NO'} (worst {worst:.1e}).")

    print()
    print(f"Optimizer quality on this PID tuning, equal budgets (30 x 3000 simulations each), "
          f"{n} seeds (0..{n - 1}; as many as fit in ~{args.quality_budget:.0f} s):")
    print()
    print("| method | median best cost | min | max | median wall [s] |")
    print("|---|---:|---:|---:|---:|")
    for m, label in (("apso", "APSO (`method=\"apso\"`, adaptive)"),
                     ("apso_thesis", "APSO eq 4.5 (`variant=\"thesis\"`)"),
                     ("pso", "PSO (`method=\"pso\"`)"),
                     ("de", "differential evolution (`method=\"de\"`)")):
        cs = [r.cost for _, r in qc_runs[m][:n]]
        ws = [w for w, _ in qc_runs[m][:n]]
        print(f"| {label} | {statistics.median(cs):.5g} | {min(cs):.5g} | {max(cs):.5g} "
              f"| {statistics.median(ws):.1f} |")
    print()
    print(f"load average at end: {loadavg()}; total {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
