"""
The model, its hover equilibrium and its linearization
======================================================

Build the symbolic chapter-3 model, check that hover is an equilibrium,
linearize it with CasADi's exact Jacobians and read off the channel transfer
functions.  Then compare the linearization with the nonlinear model after a
small roll command, to see where it stops being valid.
"""

# %%
# The model
# ---------
# :class:`~quadctl.QuadrotorModel` builds the dynamics once as CasADi
# expressions; the Table 3.1 parameters are only default values of a
# symbolic parameter vector.
import matplotlib.pyplot as plt
import numpy as np

import control
import quadctl as qc
from quadctl.channels import CHANNELS

params = qc.QuadrotorParams()
model = qc.QuadrotorModel(params)
print(model)
print("states:", model.state_names)

# %%
# Hover is an equilibrium: with ``U = (m g, 0, 0, 0)`` every derivative is
# zero, at any altitude.
x_hover = model.hover_state(z=3.0)
u_hover = model.hover_input()
print("hover input U:", u_hover.round(4), " max |xdot|:", np.abs(model.rhs(x_hover, u_hover)).max())
print(f"hover rotor speed: {params.hover_speed:.1f} rad/s")

# %%
# Linearization
# -------------
# :func:`~quadctl.linearize` returns a labelled python-control
# ``StateSpace``: ``A = df/dx`` and ``B = df/du`` evaluated exactly.
sys = qc.linearize(model, x_hover, u_hover)
print(sys.nstates, "states, inputs", sys.input_labels)
print("nonzero entries of A:")
for i, j in zip(*np.nonzero(sys.A)):
    print(f"  d {sys.state_labels[i]}' / d {sys.state_labels[j]} = {sys.A[i, j]:.4g}")

# %%
# Channel transfer functions
# --------------------------
# At hover the attitude and altitude channels are double integrators, and
# the horizontal positions quadruple integrators through the tilt.
for channel in CHANNELS:                                # every channel quadctl knows
    G = qc.channel_tf(model, channel.name)
    print(f"{channel.name:9s} {G.input_labels[0]} -> {G.output_labels[0]}:  "
          f"num {np.round(G.num[0][0], 4)}, den {G.den[0][0]}")

# %%
# Linear vs nonlinear
# -------------------
# Apply a short roll-torque pulse ``U2`` from hover, once to the nonlinear
# model (through its python-control view ``model.as_iosystem()``) and once
# to the linearization.  The roll angle agrees while it is small; the
# lateral position ``y`` drifts apart as the tilt grows, because the thrust
# direction is nonlinear in the angle.
T = np.linspace(0.0, 2.0, 401)
pulse = np.where(T < 0.2, 0.02, 0.0)                     # N, on U2
U = np.tile(u_hover[:, None], (1, T.size))
U[1] += pulse
nonlinear = control.input_output_response(model.as_iosystem(), T, U, x_hover)
linear = control.forced_response(sys, T, U - u_hover[:, None])

fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
i_phi, i_y = model.state_names.index("phi"), model.state_names.index("y")
axes[0].plot(T, np.degrees(nonlinear.states[i_phi]), label="nonlinear")
axes[0].plot(T, np.degrees(linear.states[i_phi]), "--", label="linearized")
axes[0].set(xlabel="time [s]", ylabel="roll [deg]", title="roll after a U2 pulse")
axes[1].plot(T, nonlinear.states[i_y], label="nonlinear")
axes[1].plot(T, linear.states[i_y], "--", label="linearized")
axes[1].set(xlabel="time [s]", ylabel="y [m]", title="lateral drift")
for ax in axes:
    ax.grid(True, alpha=0.3)
    ax.legend()
fig.tight_layout()
plt.show()
