"""
Step metrics and the thesis's tables
====================================

Simulate the three PID gain sets of Table 5.5 on the thesis's 15-degree
scenario, measure them with MATLAB-style :func:`~quadctl.stepinfo` and lay
the numbers out like Tables 5.1-5.4 with :func:`~quadctl.compare`.

This is a tour of the metrics and tables; the reproduction of Tables 5.1-5.5
themselves (ideal actuators, the published numbers beside ours, quadctl's own
tunings) is the study's section 5.1, ``quadctl.thesis.study.section_pid``.
"""

# %%
# Simulate the three presets
# --------------------------
# ``Scenario.tilt(15)``: roll, pitch and yaw start at 15 degrees and return
# to 0, the altitude climbs from 3 m to 4 m, 10 s at a 1 ms RK4 step.
import matplotlib.pyplot as plt

import quadctl as qc

model = qc.QuadrotorModel()
scenario = qc.Scenario.tilt(15)
labels = {"trial_and_error": "Trial and error", "pso": "Standard PSO", "apso": "Adaptive PSO"}
runs = {label: qc.simulate(model, qc.PID.preset(name), scenario, label=label)
        for name, label in labels.items()}
for run in runs.values():
    print(run)

# %%
# Step metrics
# ------------
# :func:`~quadctl.stepinfo` measures every characteristic relative to the
# change from the initial to the final value, as MATLAB does, so the
# 15 -> 0 degree recovery is measured correctly.  Angles are in rad here.
info = qc.stepinfo(runs["Adaptive PSO"])
print(info["phi"])
print(f"altitude: settles in {info['z'].SettlingTime:.2f} s, "
      f"overshoot {info['z'].Overshoot:.2f} %")

# %%
# Comparison tables
# -----------------
# One :class:`~quadctl.Table` per channel, in the thesis's layout (angles
# shown in degrees).  Tables render as Markdown, CSV or LaTeX.
tables = qc.compare(runs)
for table in tables.values():
    print(table)
    print()
print(tables["z"].to_latex(label="tab:altitude"))

# %%
# The responses
# -------------
fig = qc.plot_response(runs, title="PID, Table 5.5 gains, 15-degree scenario")
plt.show()

# %%
# The thesis's own tables
# -----------------------
# The study's section 5.1 returns Tables 5.1-5.5 with the published numbers
# next to quadctl's, as :class:`~quadctl.Table` objects (it tunes the gains
# too, so it takes longer than this page):
#
# .. code-block:: python
#
#    from quadctl.thesis.study import StudyConfig, section_pid
#
#    pid = section_pid(StudyConfig.make(quick=True))
#    print(pid.tables["table 5.1"])
