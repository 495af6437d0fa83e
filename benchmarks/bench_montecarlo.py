"""Monte-Carlo campaign speed: samples per second on local threads, a Dask
LocalCluster and a numpy + solve_ivp loop.  Not a test; prints one Markdown table.

The campaign (the goal in benchmarks/README.md: 10,000 ten-second samples with
per-channel settling time, overshoot and cost in at most 30 s on 2 cores):
Table 5.5 APSO PID gains, ``qc.Scenario.tilt(15)`` (10 s at 1 ms RK4), the
plant's mass uniform in 550-650 g and its three inertias normal with a 5 %
standard deviation; settling time and overshoot of roll, pitch, yaw and
altitude and the eq 5.1 cost of every sample, computed inside the compiled
loop (no trajectories stored).

Rows, all in one process and one run:

(a) numpy right-hand side + ``solve_ivp`` RK45 (rtol 1e-6, ``t_eval`` every
    1 ms) and :func:`quadctl.stepinfo` of the stored trajectory, one sample at a
    time (the way a campaign is written without quadctl), over ``--ivp``
    samples;
(b) ``montecarlo(..., workers=2)``: local threads of the compiled batch;
(b1) the same on one thread (diagnostic);
(c) ``montecarlo(..., workers=client)`` on a ``distributed.LocalCluster`` of two
    single-threaded worker processes (a real scheduler), over ``--dask``
    samples, checked bit for bit against the local run of the same samples;
(d) every stepinfo characteristic and the rotor statistics (the default of
    ``montecarlo``), local threads, over ``--full`` samples.

The one-off compile of the campaign loop is timed apart (the disk cache keeps
it for later runs and for the cluster's worker processes).  The machine may be
shared: the load average is printed at the start and the end.

Run::

    python benchmarks/bench_montecarlo.py [--n 10000] [--dask 2000] [--ivp 5] [--full 2000]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

import _baseline as B  # noqa: E402

METRICS = ("SettlingTime", "Overshoot")
GOAL_SAMPLES, GOAL_SECONDS = 10_000, 30.0


def loadavg():
    try:
        return "%.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "n/a"


def campaign_specs():
    from quadctl.campaigns import Normal, Uniform

    return {"mass": Uniform(0.55, 0.65), "inertia": Normal(0.0, 0.05, relative=True)}


def ivp_sample(gains, params, z0):
    """One sample the plain way: solve_ivp, then stepinfo of each channel."""
    from scipy.integrate import solve_ivp

    import quadctl as qc

    te = np.arange(10001) * 1e-3
    sol = solve_ivp(B.make_rhs(gains, params=params), (0.0, 10.0), z0, t_eval=te,
                    rtol=1e-6, atol=1e-6, events=B._events())
    out = {}
    for j, (idx, ref) in enumerate(zip((0, 2, 4, 6), B.REF)):
        s = qc.stepinfo(sol.y[idx], sol.t, yfinal=ref)
        out[j] = (s.SettlingTime, s.Overshoot)
    return float(sol.y[16, -1]), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=GOAL_SAMPLES, help="samples of rows (b), (b1)")
    ap.add_argument("--dask", type=int, default=2000, help="samples of row (c)")
    ap.add_argument("--ivp", type=int, default=5, help="samples of row (a)")
    ap.add_argument("--full", type=int, default=2000, help="samples of row (d)")
    ap.add_argument("--no-b1", action="store_true", help="skip the one-thread row")
    args = ap.parse_args(argv)
    print(f"load average at start: {loadavg()}  ({os.cpu_count()} cores, "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()})")

    import quadctl as qc
    from quadctl.campaigns import montecarlo

    from quadctl.thesis.scenarios import thesis_model

    model, pid, sc = thesis_model(), qc.PID.preset("apso", loop_output="wrench"), qc.Scenario.tilt(15)  # = baseline
    specs = campaign_specs()
    kw = dict(params=specs, metrics=METRICS, rotor=False)

    t = time.perf_counter()
    montecarlo(model, pid, sc, n=2, rng=0, workers=1, **kw)
    montecarlo(model, pid, sc, n=2, rng=0, workers=1)
    t_build = time.perf_counter() - t

    rows = []

    # (a) numpy + solve_ivp, one sample at a time
    mc_small = montecarlo(model, pid, sc, n=args.ivp, rng=1, workers=1, **kw)
    X0 = B.tilt_initial_state()
    t, c0 = time.perf_counter(), time.process_time()
    worst = 0.0
    for b in range(args.ivp):
        p = dict(B.PARAMS)
        for k in ("mass", "Ixx", "Iyy", "Izz"):      # "inertia" draws the three moments
            p[k] = float(mc_small.samples[k][b])
        cost, _ = ivp_sample(B.APSO_GAINS, p, X0)
        worst = max(worst, abs(cost - mc_small.cost[b]) / abs(mc_small.cost[b]))
    t_a = time.perf_counter() - t
    rows.append(("(a) numpy rhs + `solve_ivp` RK45 + `stepinfo`, one sample at a time",
                 args.ivp, t_a, time.process_time() - c0))

    # (b) local threads
    t, c0 = time.perf_counter(), time.process_time()
    mc = montecarlo(model, pid, sc, n=args.n, rng=2, workers=2, **kw)
    t_b = time.perf_counter() - t
    cpu_b = time.process_time() - c0
    rows.append(("(b) `montecarlo`, workers=2 (local threads)", args.n, t_b, cpu_b))
    if not args.no_b1:
        t, c0 = time.perf_counter(), time.process_time()
        mc1 = montecarlo(model, pid, sc, n=args.n, rng=2, workers=1, **kw)
        rows.append(("(b1) `montecarlo`, workers=1 (diagnostic)", args.n,
                     time.perf_counter() - t, time.process_time() - c0))
        same_b = mc1.cost.tobytes() == mc.cost.tobytes()
    else:
        same_b = None

    # (c) Dask LocalCluster
    same_c = None
    try:
        import distributed
    except ImportError:
        distributed = None
    if distributed is not None and args.dask > 0:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=":0") as cluster, \
                distributed.Client(cluster) as client:
            montecarlo(model, pid, sc, n=4, rng=0, workers=client, chunk_size=2, **kw)  # warm
            t = time.perf_counter()
            mcd = montecarlo(model, pid, sc, n=args.dask, rng=3, workers=client, **kw)
            t_c = time.perf_counter() - t
        ref = montecarlo(model, pid, sc, n=args.dask, rng=3, workers=2, **kw)
        same_c = all(getattr(mcd, f).tobytes() == getattr(ref, f).tobytes()
                     for f in ("cost", "diverged", "success")) and all(
            mcd.metrics[c][m].tobytes() == ref.metrics[c][m].tobytes()
            for c in mcd.metrics for m in mcd.metrics[c])
        rows.append(("(c) `montecarlo`, workers=Dask client (LocalCluster, 2 worker "
                     "processes x 1 thread)", args.dask, t_c, None))

    # (d) every metric and the rotor statistics
    if args.full > 0:
        t, c0 = time.perf_counter(), time.process_time()
        montecarlo(model, pid, sc, n=args.full, rng=4, workers=2, params=specs)
        rows.append(("(d) `montecarlo` default (every stepinfo metric, rotor statistics), "
                     "workers=2", args.full, time.perf_counter() - t, time.process_time() - c0))

    ivp_rate = args.ivp / t_a
    print()
    print("| row | samples | wall [s] | samples/s | x (a) | CPU ms / sample |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, n, w, cpu in rows:
        c = "n/a (worker processes)" if cpu is None else f"{1e3 * cpu / n:.2f}"
        print(f"| {name} | {n} | {w:.2f} | {n / w:.0f} | {n / w / ivp_rate:.0f} | {c} |")
    print()
    t10k = GOAL_SAMPLES / (args.n / t_b)
    t10k_cpu = GOAL_SAMPLES * cpu_b / args.n / 2
    print(f"- one-off build and compile of the campaign loops: {t_build:.1f} s")
    print(f"- goal: {GOAL_SAMPLES} samples in <= {GOAL_SECONDS:.0f} s on 2 cores -> "
          f"{t10k:.1f} s at row (b)'s rate: {'met' if t10k <= GOAL_SECONDS else 'NOT met'} "
          f"(its CPU time over 2 cores: {t10k_cpu:.1f} s, what 2 otherwise idle cores would "
          f"take; read this when the load average is above 2)")
    print(f"- success rate of (b): {100 * mc.success_rate:.2f} % "
          f"[{100 * mc.confidence_interval()[0]:.2f}, {100 * mc.confidence_interval()[1]:.2f}]")
    if same_b is not None:
        print(f"- (b1) equals (b) bit for bit: {same_b}")
    if same_c is not None:
        print(f"- (c) equals the local run of the same samples bit for bit: {same_c}")
    print(f"- (a) vs quadctl cost (RK45 rtol 1e-6 vs RK4 1 ms): largest relative "
          f"difference {worst:.1e}")
    print(f"load average at end: {loadavg()}")


if __name__ == "__main__":
    main()
