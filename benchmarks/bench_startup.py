"""Start-up: how long until a first result.  Not a test; prints one Markdown table.

Every row runs in a fresh Python process (so nothing is imported or loaded
yet), with its own compile cache (``QUADCTL_CACHE``): *empty* (a first run
on this machine) or *warm* (filled by a run of the same structure before).
The rows (the goals are in benchmarks/README.md):

* ``import quadctl``;
* a first ``qc.simulate`` (PID, Table 5.5 APSO gains, 15 degree tilt, 10 s
  at 1 ms) after the import, on an empty and on a warm cache, and which
  engine computed it (``result.backend``: the compiled loop, or CasADi's VM
  while it builds);
* a second horizon of the same structure (``t_final=5``) right after the
  first simulate, and the first simulate of a second structure (sliding
  mode) in the same process;
* a first ``qc.tune`` (APSO over the 12 PID gains, 10 particles x 5
  iterations, 2 s scenario) on an empty and a warm cache;
* with ``--reproduce``: ``quadctl reproduce --quick`` and the full
  ``quadctl reproduce`` on a warm cache (minutes).

``--tree PATH`` adds the same rows for another checkout of quadctl (run with
``PYTHONPATH=PATH``), measured in the same run, as a "before" column.  Each
row is the median of ``--repeat`` processes (min in brackets); the load
average is printed, since the machine may be shared.

Run::

    python benchmarks/bench_startup.py [--repeat 3] [--tree ../old-checkout] [--reproduce]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_PRELUDE = """
import json, sys, time
t0 = time.perf_counter()
import quadctl as qc
out = {"import": time.perf_counter() - t0}
def timed(name, f):
    t = time.perf_counter()
    r = f()
    out[name] = time.perf_counter() - t
    return r
"""

_SIMULATE = _PRELUDE + """
m, pid, sc = qc.QuadrotorModel(), qc.PID.preset("apso"), qc.Scenario.tilt(15)
r = timed("first simulate", lambda: qc.simulate(m, pid, sc))
out["engine"] = getattr(r, "backend", "c")
r2 = timed("second horizon", lambda: qc.simulate(m, pid, sc.replace(t_final=5.0)))
out["engine2"] = getattr(r2, "backend", "c")
r3 = timed("second structure", lambda: qc.simulate(m, qc.SlidingMode(), sc))
out["engine3"] = getattr(r3, "backend", "c")
print("RESULT" + json.dumps(out))
"""

_TUNE = _PRELUDE + """
space = {f"{c}_{g}": (0.01, 100.0) for c in ("roll", "pitch", "yaw", "altitude")
         for g in ("kp", "ki", "kd")}
sc = qc.Scenario.tilt(15, t_final=2.0)
timed("first tune", lambda: qc.tune(qc.PID.preset("apso"), space, sc, method="apso",
                                    popsize=10, maxiter=5, rng=0, progress=False))
print("RESULT" + json.dumps(out))
"""


def loadavg() -> str:
    try:
        return "%.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "n/a"


def run(code: str, tree: Path, cache: str, timeout: float = 900) -> dict:
    """Run ``code`` in a fresh interpreter importing quadctl from ``tree``."""
    env = dict(os.environ, QUADCTL_CACHE=cache, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    env.pop("QUADCTL_NO_COMPILE", None)
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=timeout, cwd=tempfile.gettempdir())
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise RuntimeError(f"the measured process failed ({tree}):\n{p.stderr[-2000:]}")
    line = next(ln for ln in p.stdout.splitlines() if ln.startswith("RESULT"))
    out = json.loads(line[len("RESULT"):])
    out["process"] = wall
    return out


def reproduce(tree: Path, cache: str, quick: bool) -> float:
    env = dict(os.environ, QUADCTL_CACHE=cache, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    out = tempfile.mkdtemp(prefix="quadctl_repro_")
    cmd = [sys.executable, "-m", "quadctl", "reproduce", "--out", out, "--overwrite"]
    if quick:
        cmd.insert(4, "--quick")
    try:
        t = time.perf_counter()
        subprocess.run(cmd, env=env, check=True, capture_output=True, timeout=3600,
                       cwd=tempfile.gettempdir())
        return time.perf_counter() - t
    finally:
        shutil.rmtree(out, ignore_errors=True)


def measure(tree: Path, repeat: int, with_reproduce: bool) -> dict:
    """Every row for one checkout: name -> list of seconds (and the engines seen)."""
    rows: dict = {}

    def add(name, v):
        rows.setdefault(name, []).append(v)

    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="quadctl_cache_") as cache:
            cold = run(_SIMULATE, tree, cache)       # empty cache
            warm = run(_SIMULATE, tree, cache)       # the same structures, compiled
            add("import quadctl", cold["import"])
            add("first simulate, empty cache", cold["first simulate"])
            add("engine of that run", cold["engine"])
            add("first simulate, warm cache", warm["first simulate"])
            add("second horizon, same process (empty cache)", cold["second horizon"])
            add("second structure, same process (empty cache)", cold["second structure"])
            add("whole process, empty cache", cold["process"])
        with tempfile.TemporaryDirectory(prefix="quadctl_cache_") as cache:
            add("first tune, empty cache", run(_TUNE, tree, cache)["first tune"])
            add("first tune, warm cache", run(_TUNE, tree, cache)["first tune"])
    if with_reproduce:
        with tempfile.TemporaryDirectory(prefix="quadctl_cache_") as cache:
            reproduce(tree, cache, quick=True)  # warm the cache
            add("reproduce --quick, warm cache", reproduce(tree, cache, quick=True))
            add("reproduce (full), warm cache", reproduce(tree, cache, quick=False))
    return rows


def cell(vals) -> str:
    if isinstance(vals[0], str):
        return ", ".join(sorted(set(vals)))
    med = statistics.median(vals)
    return f"{med:.3f} s ({min(vals):.3f})" if len(vals) > 1 else f"{med:.3f} s"


GOALS = {"import quadctl": "<= 0.3 s", "first simulate, empty cache": "<= 2 s",
         "reproduce --quick, warm cache": "<= 30 s", "reproduce (full), warm cache": "<= 120 s"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="processes per row")
    ap.add_argument("--tree", type=Path, help="another checkout, measured as 'before'")
    ap.add_argument("--reproduce", action="store_true",
                    help="also time quadctl reproduce (quick and full; minutes)")
    args = ap.parse_args(argv)
    print(f"load average at start: {loadavg()}  ({os.cpu_count()} cores, "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()})",
          file=sys.stderr)
    trees = [("this checkout", ROOT)]
    if args.tree is not None:
        trees.insert(0, (f"{args.tree}", args.tree.resolve()))
    results = {}
    for label, tree in trees:
        print(f"measuring {label} ...", file=sys.stderr)
        results[label] = measure(tree, args.repeat, args.reproduce)
    names = list(results[trees[-1][0]])
    head = ["row"] + [lab for lab, _ in trees] + ["goal"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for n in names:
        cells = [cell(results[lab][n]) if n in results[lab] else "-" for lab, _ in trees]
        print(f"| {n} | " + " | ".join(cells) + f" | {GOALS.get(n, '')} |")
    print(textwrap.dedent(f"""
        median of {args.repeat} processes (min); load average at end: {loadavg()}"""))


if __name__ == "__main__":
    main()
