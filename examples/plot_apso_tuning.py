"""
Tuning the PID with PSO and adaptive PSO
========================================

Tune the roll and pitch loops of the PID with standard PSO (eqs 4.1-4.4),
the thesis's adaptive PSO (eq 4.5, ``variant="thesis"``) and quadctl's
default adaptive PSO (``variant="adaptive"``: eq 4.5 in a constriction band
with elitist learning) on the same budget, against eq 5.1 integrated over
the run, and compare their convergence.
"""

# %%
# The tuning problem
# ------------------
# :func:`~quadctl.tune` turns a gain space into a vectorized fitness: each
# call evaluates the whole swarm in one compiled batch simulation.  The
# budget is small so that the example runs in seconds: 12 particles, 15
# iterations, 5 s horizon.
import matplotlib.pyplot as plt

import quadctl as qc

space = {"roll_kp": (1.0, 100.0), "roll_ki": (0.0, 5.0), "roll_kd": (1.0, 50.0),
         "pitch_kp": (1.0, 100.0), "pitch_ki": (0.0, 5.0), "pitch_kd": (1.0, 50.0)}
scenario = qc.Scenario.tilt(15, t_final=5.0)
budget = dict(popsize=12, maxiter=15, rng=2019)

methods = {"pso": {"method": "pso"},
           "apso (eq 4.5)": {"method": "apso", "variant": "thesis"},
           "apso (default)": {"method": "apso"}}
results = {name: qc.tune(qc.PID(), space, scenario, cost="thesis", **how, **budget)
           for name, how in methods.items()}
for method, res in results.items():
    print(res)
    print(res.table())

# %%
# Convergence
# -----------
# :func:`~quadctl.plot_convergence` draws the best cost per iteration from
# each optimizer's history.
fig, ax = plt.subplots(figsize=(6, 4))
qc.plot_convergence({f"{m} ({r.n_simulations} simulations)": r.optimizer_result
                     for m, r in results.items()}, ax=ax)
ax.set_title("PID tuning, eq 5.1 integrated (roll and pitch loops)")
plt.show()

# %%
# The tuned controllers
# ---------------------
# Simulate both on the full 10-second scenario next to the thesis's APSO
# gains.  Eq 5.1 alone rewards reaching the reference as fast as possible,
# whatever the overshoot, so the tuned gains run to the edge of the box.  A
# small penalty on the control effort (the applied wrench's deviation from
# hover) gives a well-damped result at the same budget.
damped = qc.tune(qc.PID(), space, scenario, cost=qc.Cost("ise", effort=1e-3),
                 method="apso", **budget)
model = qc.QuadrotorModel()
full = qc.Scenario.tilt(15)
runs = {"thesis APSO gains": qc.simulate(model, qc.PID.preset("apso"), full)}
for method, res in results.items():
    runs[f"quadctl {method}"] = qc.simulate(model, res.controller, full)
runs["quadctl APSO + effort"] = qc.simulate(model, damped.controller, full)
print(qc.compare(runs, channels="phi"))
fig = qc.plot_response(runs, channels=("phi", "theta"), title="tuned PIDs")
plt.show()
