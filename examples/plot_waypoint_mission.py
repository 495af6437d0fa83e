"""
A waypoint mission flown by the three laws
==========================================

The thesis controls attitude and altitude only.  Wrapped in the outer
position loop (:class:`~quadctl.controllers.position.PositionController`),
each of its laws flies a mission: waypoints joined by minimum-snap segments,
checked against the airframe before it is flown, tracked by the PID, the
sliding-mode and the backstepping law, compared in a table, drawn in 3-D and
animated.
"""

# %%
# The mission
# -----------
# Four waypoints, a peak speed of 1 m/s per segment and a one-second rest at
# each.  The feasibility check compares the thrust and tilt the mission
# needs with the rotors of the "realistic actuators" runs (thrust-to-weight
# ratio 2).
import matplotlib.pyplot as plt

import quadctl as qc
from quadctl.controllers.position import PositionController
from quadctl.thesis.scenarios import REALISTIC_OMEGA_MAX
from quadctl.tracking import animate, feasibility_table, plot_trajectory_3d, tracking_table
from quadctl.trajectories import InfeasibleTrajectory, waypoints

points = [(0, 0, 1), (2, 0, 1.5), (2, 2, 2), (0, 0, 1)]
mission = waypoints(points, speed=1.0, dwell=1.0, name="mission")
rotors = qc.QuadrotorParams(omega_max=float(REALISTIC_OMEGA_MAX))
print(feasibility_table(mission.feasibility(rotors)).to_markdown())

# %%
# The same mission ten times faster is refused before it is flown, naming
# the segment and by how much it exceeds the limit:
try:
    waypoints(points, speed=10.0, name="too fast").scenario(params=rotors)
except InfeasibleTrajectory as err:
    print(str(err)[:300], "...")

# %%
# Flying it
# ---------
# Backstepping at the wrench level (the position loop asks the inner law for
# the wrench; the thrust is the outer loop's).
model = qc.QuadrotorModel()
scenario = mission.scenario(params=rotors)
laws = {"PID (APSO)": qc.PID.preset("apso"), "sliding mode": qc.SlidingMode(),
        "backstepping": qc.Backstepping(level="wrench")}
runs = {name: qc.simulate(model, PositionController(law), scenario, label=name)
        for name, law in laws.items()}
print(tracking_table(runs, mission, tolerance=0.05).to_markdown())

# %%
# In space
# --------
fig = plot_trajectory_3d(runs, mission, title="Waypoint mission")
plt.show()

# %%
# The animation (a GIF through Pillow; an ``.mp4`` path uses ffmpeg where it
# exists).
path = animate(runs, "waypoint_mission.gif", mission, fps=5, speed=4.0, dpi=50)
print(path, path.stat().st_size > 0)
