"""Optimizer quality at equal budgets: quadctl's PSO/APSO vs scipy, pyswarms,
pymoo.  Not a test; prints Markdown tables.

Protocol (benchmarks/README.md, "optimizer quality"): 10-D, 30 particles x 200
iterations = 6000 cost evaluations per run for every method, median best
cost over 10 seeds, on

===========  ====================  ===========
function     bounds (every dim)    minimum
===========  ====================  ===========
sphere       [-5.12, 5.12]         0 at 0
Rosenbrock   [-2.048, 2.048]       0 at 1
Rastrigin    [-5.12, 5.12]         0 at 0
Ackley       [-32.768, 32.768]     0 at 0
===========  ====================  ===========

How the budget is matched (every method evaluates exactly 6000 points):

* quadctl ``pso``/``apso``/``differential_evolution``: ``maxiter=199``
  (initial swarm + 199 updates; DE with ``polish=False``).
* pyswarms ``GlobalBestPSO``: ``iters=200`` (it evaluates, then moves, 200
  times); library defaults otherwise (periodic boundary handling, no velocity
  clamp); seeded through numpy's global state, which is all it offers.
* pymoo ``PSO(adaptive=True)``: ``n_gen=200`` (generation 1 is the initial
  population); library defaults otherwise.

All costs are vectorized, so the ms/run column measures the optimizers'
own overhead.  Run::

    python benchmarks/bench_optimizers.py [--seeds 10]

pyswarms and pymoo are optional; missing ones are skipped with a note.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir))

from quadctl.optimize import apso, differential_evolution, pso  # noqa: E402
from quadctl.optimize.functions import ackley, rastrigin, rosenbrock, sphere  # noqa: E402


# --------------------------------------------------------------------------
# test functions, vectorized: X (n, d) -> (n,)
# --------------------------------------------------------------------------
PROBLEMS = {
    "sphere": (sphere, 5.12),
    "Rosenbrock": (rosenbrock, 2.048),
    "Rastrigin": (rastrigin, 5.12),
    "Ackley": (ackley, 32.768),
}


# --------------------------------------------------------------------------
# runners: (f, b, dim, popsize, iters, seed) -> (best cost, nfev)
# --------------------------------------------------------------------------
def _qc(method, **kw):
    def run(f, b, d, n, iters, seed):
        r = method(f, [(-b, b)] * d, popsize=n, maxiter=iters - 1, rng=seed,
                   vectorized=True, **kw)
        return r.fun, r.nfev
    return run


def _pyswarms(options):
    import pyswarms as ps

    def run(f, b, d, n, iters, seed):
        np.random.seed(seed)
        lo, hi = -b * np.ones(d), b * np.ones(d)
        opt = ps.single.GlobalBestPSO(n_particles=n, dimensions=d,
                                      options=dict(options), bounds=(lo, hi))
        cost, _ = opt.optimize(f, iters=iters, verbose=False)
        return float(cost), n * iters
    return run


def _pymoo():
    from pymoo.algorithms.soo.nonconvex.pso import PSO
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    class _P(Problem):
        def __init__(self, f, b, d):
            super().__init__(n_var=d, n_obj=1, xl=-b * np.ones(d),
                             xu=b * np.ones(d))
            self.f = f

        def _evaluate(self, X, out, *args, **kwargs):
            out["F"] = self.f(X)

    def run(f, b, d, n, iters, seed):
        res = minimize(_P(f, b, d), PSO(pop_size=n, adaptive=True),
                       ("n_gen", iters), seed=seed, verbose=False)
        return float(res.F[0]), int(res.algorithm.evaluator.n_eval)
    return run


DEFAULT_LABEL = "qc apso (default: variant='adaptive')"


def methods():
    """(label, runner or None, note) in table order."""
    out = [
        (DEFAULT_LABEL, _qc(apso), ""),
        ("qc apso variant='thesis' (eq 4.5)", _qc(apso, variant="thesis"),
         ""),
        ("qc apso variant='linear'", _qc(apso, variant="linear"), ""),
        ("qc pso (default: w 0.9->0.4, c=2)", _qc(pso), ""),
        ("qc pso (Clerc: w=.7298, c=1.49618)",
         _qc(pso, w=0.7298, c1=1.49618, c2=1.49618), ""),
        ("scipy DE (qc wrapper, best1bin)", _qc(differential_evolution), ""),
    ]
    try:
        import pyswarms  # noqa: F401
        logging.getLogger("pyswarms").setLevel(logging.ERROR)
        out += [("pyswarms GlobalBest (doc: c1=.5, c2=.3, w=.9)",
                 _pyswarms(dict(c1=0.5, c2=0.3, w=0.9)), "ext"),
                ("pyswarms GlobalBest (Clerc: c=1.49618, w=.7298)",
                 _pyswarms(dict(c1=1.49618, c2=1.49618, w=0.7298)), "ext")]
    except ImportError:
        out += [("pyswarms GlobalBest", None, "pyswarms not installed"),
                ("pyswarms GlobalBest (Clerc)", None,
                 "pyswarms not installed")]
    try:
        import pymoo  # noqa: F401
        out += [("pymoo PSO(adaptive=True)", _pymoo(), "ext")]
    except ImportError:
        out += [("pymoo PSO(adaptive=True)", None, "pymoo not installed")]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--dim", type=int, default=10)
    ap.add_argument("--popsize", type=int, default=30)
    ap.add_argument("--iters", type=int, default=200)
    args = ap.parse_args(argv)
    d, n, iters, seeds = args.dim, args.popsize, args.iters, args.seeds

    warnings.filterwarnings("ignore")  # pymoo's compiled-extension notice
    rows, notes = [], []
    for label, run, note in methods():
        if run is None:
            notes.append(f"- {label}: skipped ({note}).")
            continue
        meds, t_total, n_runs = [], 0.0, 0
        for name, (f, b) in PROBLEMS.items():
            vals = []
            for s in range(seeds):
                t0 = time.perf_counter()
                fun, nfev = run(f, b, d, n, iters, s)
                t_total += time.perf_counter() - t0
                n_runs += 1
                if nfev != n * iters:
                    notes.append(f"- {label} on {name}, seed {s}: used "
                                 f"{nfev} evaluations, not {n * iters}.")
                vals.append(fun)
            meds.append(float(np.median(vals)))
        rows.append((label, meds, 1e3 * t_total / n_runs, note == "ext"))
        print(f"  done: {label}", file=sys.stderr, flush=True)

    print(f"\n### Median best cost, {d}-D, {n} particles x {iters} "
          f"iterations ({n * iters} evaluations), {seeds} seeds\n")
    head = ["method"] + [f"{k} (±{b:g})" for k, (_, b) in PROBLEMS.items()]
    print("| " + " | ".join(head + ["ms/run"]) + " |")
    print("|" + "---|" * (len(head) + 1))
    for label, meds, ms, _ in rows:
        cells = [f"{m:.3g}" for m in meds]
        print(f"| {label} | " + " | ".join(cells) + f" | {ms:.1f} |")

    ext = [r for r in rows if r[3]]
    if ext:
        best_ext = np.min([r[1] for r in ext], axis=0)
        print("\n### qc methods vs the best external median "
              "(ratio qc/best-external; <= 1 means match or beat)\n")
        print("| method | " + " | ".join(PROBLEMS) + " |")
        print("|" + "---|" * (len(PROBLEMS) + 1))
        for label, meds, _, is_ext in rows:
            if is_ext:
                continue
            cells = []
            for m, e in zip(meds, best_ext):
                ratio = m / e if e > 0 else (1.0 if m == 0 else np.inf)
                cells.append(f"{ratio:.3g}" + (" ✓" if ratio <= 1 else ""))
            print(f"| {label} | " + " | ".join(cells) + " |")
        print("\nbest external median: " + ", ".join(
            f"{k} {v:.3g}" for k, v in zip(PROBLEMS, best_ext)))
        ext_labels = [r[0] for r in ext]
        default = next((r for r in rows if r[0] == DEFAULT_LABEL), None)
        if default is not None:
            print("\n### Goal: the default `qc.apso` matches or beats the "
                  "best external optimizer on every function\n")
            met = []
            for k, m, e, who in zip(PROBLEMS, default[1], best_ext,
                                    np.argmin([r[1] for r in ext], axis=0)):
                ok = m <= e
                met.append(ok)
                print(f"- {k}: default apso {m:.3g} vs best external "
                      f"{e:.3g} ({ext_labels[who]}): "
                      f"{'MATCHES/BEATS' if ok else 'LOSES'}")
            print(f"\nGoal {'MET' if all(met) else 'NOT MET'} "
                  f"({sum(met)} of {len(met)} functions).")
    if notes:
        print("\nNotes:\n" + "\n".join(notes))


if __name__ == "__main__":
    main()
