"""
Which law works where: robustness and regions of attraction
===========================================================

Chapter 5 compares its three control laws at a handful of points (three
masses, two initial tilts).  Measure instead: run PID (Table 5.5 APSO
gains), sliding mode and backstepping over a Monte-Carlo sample of plant
masses and inertias, and sweep the initial roll and pitch to find the
largest tilt each law recovers from, with ideal and with rotor-speed-limited
actuators (thrust-to-weight 2).
"""

# %%
# The three laws
# --------------
# PID and sliding mode command the wrench ``U1..U4``; backstepping, as in the
# thesis's section 5.4, runs at the motor-voltage level.  Every law keeps the
# model's nominal parameters: the samples are the plant's.
import matplotlib.pyplot as plt
import numpy as np

import quadctl as qc
from quadctl.campaigns import Normal, Uniform, montecarlo, region_of_attraction

wrench = qc.QuadrotorModel(ideal_actuators=True)
voltage = qc.QuadrotorModel(actuation="voltage")
laws = {"PID (APSO)": (wrench, qc.PID.preset("apso")),
        "Sliding mode": (wrench, qc.SlidingMode()),
        "Backstepping": (voltage, qc.Backstepping(level="voltage"))}

# %%
# Mass and inertia uncertainty
# ----------------------------
# The mass uniform in 550-650 g (the thesis's range), the inertia tensor
# drawn as one (``"inertia"``: the mass's spread along each body axis normal
# with a 10 % standard deviation, so that every sample is a rigid body), the
# thesis's 15-degree scenario.  The same
# seed gives the same samples for every law.  A run succeeds when it does
# not diverge and every channel ends within its settling band (2 % of the
# change, at least 0.01 rad or m) of its reference.
uncertainty = {"mass": Uniform(0.55, 0.65), "inertia": Normal(0, 0.1, relative=True)}
scenario = qc.Scenario.tilt(15)
campaigns = {label: montecarlo(model, law, scenario, n=100, params=uncertainty, rng=2019,
                               label=label)
             for label, (model, law) in laws.items()}
for mc in campaigns.values():
    print(mc)
print(campaigns["PID (APSO)"].summary().to_markdown())

# %%
# The spread of the altitude settling time and of the cost over the sample:
fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
for label, mc in campaigns.items():
    for ax, (name, channel) in zip(axes, (("SettlingTime", "altitude"), ("cost", None))):
        v = mc.metric(name, channel)
        ax.hist(v[np.isfinite(v)], bins=20, alpha=0.5, label=label)
axes[0].set_xlabel("altitude settling time [s]")
axes[1].set_xlabel("cost (eq 5.1)")
axes[0].set_ylabel("samples")
axes[1].legend(fontsize="small")
fig.tight_layout()

# %%
# Response envelopes of the sliding-mode law: the median and the 5-95 %
# band of 30 re-simulated samples.
fig = campaigns["Sliding mode"].envelope(n=30, channels=["roll", "altitude"])

# %%
# Regions of attraction
# ---------------------
# From which initial roll and pitch does each law recover (yaw 0, hover at
# 3 m commanded to 4 m, 10 s)?  Ideal actuators, then rotors limited to a
# thrust-to-weight ratio of 2 (each rotor clipped), the priority
# allocation (torques kept, collective thrust moved into range) for the
# wrench-level laws, and the saturation-aware backstepping
# (``saturation="priority"``: the law itself asks only for a wrench the
# rotors it believes in can deliver; its model carries the limits).
hover = qc.QuadrotorParams().hover_speed
limited = qc.QuadrotorParams(omega_max=round(2 ** 0.5 * hover))
priority = qc.QuadrotorModel(allocation="priority")
clip = qc.QuadrotorModel()
grid = {}
for label, (model, law) in laws.items():
    grid[f"{label}, ideal"] = (model, law)
    grid[f"{label}, limited"] = (model if model is voltage else clip, law, limited)
grid["Sliding mode, limited, priority"] = (priority, laws["Sliding mode"][1], limited)
grid["Backstepping, limited, saturation-aware"] = (
    qc.QuadrotorModel(limited, actuation="voltage"),
    qc.Backstepping(level="voltage", saturation="priority"), limited)
roa = region_of_attraction(grid, roll=np.arange(0, 81, 10), pitch=np.arange(0, 81, 10))
print(roa.table().to_markdown())

# %%
# Green: recovered; amber: neither diverged nor settled (with every rotor at
# its limit a tilted quadrotor can be held in the air with no torque left
# to level it: at 45 degrees of roll and pitch, ``cos 45 cos 45 = 1/2`` of
# twice the weight is exactly the weight); red: diverged.
fig = roa.heatmap()
plt.show()
