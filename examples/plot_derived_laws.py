"""
Sliding mode and backstepping, derived from the model
=====================================================

The sliding-mode and backstepping laws are not typed in: quadctl derives
them from the CasADi model (input gains by ``jacobian``, drift by setting the
input to zero, virtual-control derivatives by automatic differentiation along
the flow).  Print the derived laws, then fly the thesis's hardest scenario,
55 degrees of roll, pitch and yaw, which the thesis reports its linear PID
cannot handle.
"""

# %%
# The derived laws
# ----------------
# ``describe()`` prints the channel dynamics ``y'' = f + g U`` the model
# gives and the resulting commands, in named symbols.
import matplotlib.pyplot as plt

import quadctl as qc

smc = qc.SlidingMode()                       # Table 5.15 gains, sign(s)
print(smc.describe())

# %%
# The backstepping design at the wrench level (four steps); the
# voltage-level variant adds a fifth step down to the motor voltages.
backstepping = qc.Backstepping(level="wrench")   # Table 5.10 matrices
print(backstepping.describe(max_chars=300))

# %%
# The 55-degree scenario
# ----------------------
model = qc.QuadrotorModel()
scenario = qc.Scenario.tilt(55)
runs = {
    "PID (APSO gains)": qc.simulate(model, qc.PID.preset("apso"), scenario),
    "sliding mode": qc.simulate(model, smc, scenario),
    "backstepping": qc.simulate(model, backstepping, scenario),
}
for label, run in runs.items():
    print(f"{label:18s} {run!r}")
print(qc.compare(runs, channels="phi"))
print(qc.compare(runs, channels="z"))

# %%
# With quadctl's reading of the PID (negative feedback, tilt-compensated
# gravity; see the thesis errata page) the APSO PID recovers from 55 degrees
# as well.  The sliding-mode law asks for more than the rotors can give:
# the saturation fraction in its ``repr`` tells how often a rotor was
# clipped.  A diverged run would be drawn up to its divergence and marked.
fig = qc.plot_response(runs, title="55-degree initial attitude")
plt.show()

# %%
# The sliding variables converge to zero, and the Lyapunov function
# ``V = (e^2 + s^2)/2`` of eq 4.45 decreases along the closed loop
# (``dV/dt`` is computed symbolically, not by differencing).
s = smc.sliding_surface(runs["sliding mode"])
trace = smc.lyapunov(runs["sliding mode"])
fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
t = runs["sliding mode"].t
for channel, values in s.items():
    axes[0].plot(t, values, label=channel)
axes[0].set(xlabel="time [s]", ylabel="s", title="sliding variables", yscale="symlog")
axes[1].semilogy(t, trace.V)
axes[1].set(xlabel="time [s]", ylabel="V", title="Lyapunov function (eq 4.45)")
for ax in axes:
    ax.grid(True, alpha=0.3)
axes[0].legend()
fig.tight_layout()
plt.show()
