"""Compiled closed-loop simulation: the closed loop, its runs and their results.

The closed loop (plant + control law + controller states + a running cost)
is one CasADi expression, composed from stages (:mod:`quadctl.stages`) by
one builder (:class:`~quadctl.simulation.closedloop.ClosedLoop`).  One
fixed-step RK4 step of it (:mod:`quadctl.simulation.step`) is rolled over
the horizon (:mod:`quadctl.simulation.rolls`): every sample kept for
trajectories, the final state only for costs.  Each roll is one C loop
around the step's C code, compiled with the system C compiler in the
background and cached on disk (see ``quadctl._compile``), with the number
of steps, of runs and of threads as arguments; CasADi's VM runs the same
step, with the same numbers bit for bit, where no compiler exists and for
small runs while the C library builds.  Batches (many gain vectors,
parameter sets or initial states) are one call for the whole batch,
spread over threads.

Gains ``k``, plant parameters ``p``, controller parameters ``pc`` and the
scenario's numbers ``s`` (with the step ``dt``) are constant inputs of the
roll (passed once, read by every step), so one compiled loop serves any
gains, masses, setpoints, disturbance sizes, steps and horizons.

Divergence (the finiteness rule, the same on every path: :func:`simulate`,
:func:`simulate_batch`, :func:`evaluate_cost`, with or without sample and
hold, at every actuation level): sample ``k`` (time ``k dt``) is bad if its
state (with the controller's states and the running cost), its command,
its reference values, its disturbance or the vector field there has a NaN
or infinite entry, or if its state has ``|phi|`` or ``|theta|`` at or
beyond 90 degrees (a tilt past 90 degrees, upside down: the Euler angles'
singularity, and a loss of control for a quaternion model, where the
scenario's bounds on ``phi`` and ``theta`` replace this limit), an entry
beyond ``1e10`` or an entry outside the scenario's ``bounds``.  The first bad sample ends the run: the result keeps
the good samples before it (none if sample 0 is bad), ``diverged`` is
true, ``t_diverged`` is that sample's time and the cost is ``inf`` -- never
NaN.  (The last sample, which no step follows, is tested once after the
roll; a trajectory's outputs -- wrench, rotor speeds -- are checked as
well.)  Arguments are
checked before any work: a non-finite ``x0`` or gain, or a batch argument
of the wrong type or length, raises instead of running.

Submodules: ``closedloop`` (:class:`ClosedLoop`, :func:`closed_loop`),
``parts`` (the built-in stages), ``step`` (the RK4 step), ``rolls`` (the
compiled and VM rolls), ``runs`` (:func:`simulate`, :func:`simulate_batch`,
:func:`evaluate_cost`), ``results`` (:class:`SimulationResult`,
:class:`CostResult`).

Examples
--------
>>> import quadctl as qc
>>> import quadctl.simulation as sim
>>> r = sim.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=0.5))
>>> isinstance(r, sim.SimulationResult)
True
"""

from .closedloop import ClosedLoop, clear_cache, closed_loop
from .results import CostResult, SimulationResult
from .openloop import input_response
from .runs import evaluate_cost, simulate, simulate_batch
from .mpc import MPCRun, simulate_mpc

__all__ = ["simulate", "simulate_batch", "evaluate_cost", "input_response", "SimulationResult",
           "simulate_mpc", "MPCRun",
           "CostResult", "ClosedLoop", "closed_loop", "clear_cache"]
