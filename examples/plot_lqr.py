"""
An LQR designed with python-control, flown in the nonlinear model
=================================================================

Design a linear-quadratic regulator with ``control.lqr`` on quadctl's exact
hover linearization, fly it in the nonlinear simulation through the
linear-law adapter :class:`~quadctl.controllers.StateFeedback` -- no
hand-written controller class -- and set it next to the thesis's PID with
the adaptive-PSO gains (Table 5.5) on the 15-degree scenario.
"""

# %%
# The linearization
# -----------------
# :func:`~quadctl.linearize` returns a labelled ``control.StateSpace``:
# ``dx' = A dx + B du`` about hover at ``z = 4 m`` (the scenario's target),
# states ``phi, dphi, theta, ..., y, dy`` and inputs ``U1..U4``
# (collective thrust [N], roll and pitch thrust differences [N] and the
# yaw torque [N m]).
import matplotlib.pyplot as plt
import numpy as np

import control as ct
import quadctl as qc
from quadctl.channels import ANGLE_CHANNELS, ATTITUDE_ALTITUDE, channel, channels
from quadctl.controllers import StateFeedback

model = qc.QuadrotorModel()
z_op = 4.0
lin = qc.linearize(model, {"z": z_op})
print(lin.nstates, "states:", ", ".join(lin.state_labels))

# %%
# The design
# ----------
# The thesis's laws control roll, pitch, yaw and altitude and leave the
# horizontal position free; to compare like with like, the LQR is designed
# on those eight states (each channel's state and rate, from the channel
# table), a sub-block of the linearization.  Weights by Bryson's rule: one
# over the square of the deviation we accept -- 5 degrees on the angles,
# 1 rad/s on their rates, 10 cm and 0.5 m/s on the altitude -- and of the
# inputs' sizes (2 N of collective thrust, 0.5 N of thrust difference for
# roll and pitch, 0.1 N m of yaw torque).
states = [s for c in channels(ATTITUDE_ALTITUDE) for s in (c.state, c.rate)]
idx = [lin.state_labels.index(s) for s in states]
A, B = lin.A[np.ix_(idx, idx)], lin.B[idx, :]
accept = {}
for name in ANGLE_CHANNELS:
    accept[channel(name).state], accept[channel(name).rate] = np.radians(5.0), 1.0
accept["z"], accept["dz"] = 0.1, 0.5
Q = np.diag([1.0 / accept[s] ** 2 for s in states])
R = np.diag([1.0 / 2.0 ** 2, 1.0 / 0.5 ** 2, 1.0 / 0.5 ** 2, 1.0 / 0.1 ** 2])
K, _, poles = ct.lqr(A, B, Q, R)
print("states:", ", ".join(states))
print("slowest closed-loop pole of the design: %.3f 1/s" % -poles.real.max())

lqr = StateFeedback(K, {"z": z_op}, states=states)
print(lqr)

# %%
# The adapter flies ``u = u_op - K (x - x_t)``: ``u_op`` is the hover wrench
# (``U1 = m g``), and the target ``x_t`` is the operating point with the
# scenario's references put in (``z_ref = 4 m``, the angles' 0).  So the
# closed loop's linearization has the design's poles, plus the four poles at
# zero of the free ``x, dx, y, dy``:
cl = qc.closed_loop(model, lqr).linearize({"altitude": z_op})
expected = np.concatenate([poles, np.zeros(4)])
print("closed-loop poles = eig(A - B K) and 4 x 0:",
      bool(np.allclose(np.sort_complex(cl.poles()), np.sort_complex(expected), atol=1e-8)))

# %%
# Flying it next to the thesis's PID
# ----------------------------------
# Roll, pitch and yaw start at 15 degrees, the altitude at 3 m; both laws
# must bring the angles to 0 and the altitude to 4 m.
scenario = qc.Scenario.tilt(15, z_ref=z_op)
runs = {
    "LQR (python-control)": qc.simulate(model, lqr, scenario, label="LQR"),
    "PID, adaptive PSO": qc.simulate(model, qc.PID.preset("apso"), scenario, label="PID"),
}
for label, run in runs.items():
    peak = np.abs(run.wrench).max(axis=0)
    print(f"{label}: cost (eq 5.1) {run.cost:.4g}; peak |U1..U4| "
          + ", ".join(f"{v:.3g}" for v in peak))

# %%
# The cost is the thesis's fitness eq 5.1, ``0.25 (e_phi^2 + e_theta^2 +
# e_psi^2 + e_z^2)``, integrated over the 10 s (rad and m).  The LQR gets
# the lower cost with an order of magnitude smaller peak commands: the PID's
# derivative terms kick at the start (and briefly saturate the rotors).
# The LQR's price is elsewhere: it needs every rate measured and the model
# it was designed on; ``Q`` and ``R`` are its knobs.

# %%
# Step metrics of both (MATLAB ``stepinfo`` semantics, measured on the
# recovery from 15 degrees to 0; angles shown in degrees):
tables = qc.compare(runs, channels=ATTITUDE_ALTITUDE)
for table in tables.values():
    print(table)
    print()

# %%
# The responses
# -------------
fig = qc.plot_response(runs, channels=ATTITUDE_ALTITUDE,
                       title="LQR on the linearization vs the thesis's PID, 15-degree tilt")
plt.show()
