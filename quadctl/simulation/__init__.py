"""Compiled closed-loop simulation: the closed loop, its runs and their results.

The closed loop (plant + control law + controller states + a running cost)
is one CasADi expression, built by one builder
(:class:`~quadctl.simulation.closedloop.ClosedLoop`).  One fixed-step RK4
step of it is an SX Function, rolled over the horizon: for trajectories,
compiled, one C loop around CasADi's generated code of the step writes
every sample straight into the outputs (on CasADi's VM, ``mapaccum`` rolls
the same step); ``fold`` keeps only the final state (costs, for tuning).
The rolled Function is compiled with the system C compiler and cached on
disk (see ``quadctl._compile``); where no compiler exists CasADi's VM runs
the same step with the same results.  Batches (many gain vectors, parameter
sets or initial states) go through ``Function.map`` with threads, one call
for the whole batch.

Gains ``k``, plant parameters ``p``, controller parameters ``pc`` and the
scenario's numbers ``s`` are constant inputs of the rolled Function (passed
once, read by every step), so one compiled loop serves any
gains, masses, setpoints and disturbance sizes.

Divergence (the finiteness rule, the same on every path: :func:`simulate`,
:func:`simulate_batch`, :func:`evaluate_cost`, with or without sample and
hold, at every actuation level): sample ``k`` (time ``k dt``) is bad if its
state (with the controller's states and the running cost), its command,
its reference values, its disturbance or the vector field there has a NaN
or infinite entry, or if its state has ``|phi|`` or ``|theta|`` at or
beyond 90 degrees, an entry beyond ``1e10`` or an entry outside the
scenario's ``bounds``.  The first bad sample ends the run: the result keeps
the good samples before it (none if sample 0 is bad), ``diverged`` is
true, ``t_diverged`` is that sample's time and the cost is ``inf`` -- never
NaN.  (The last sample, which no step follows, is tested once after the
roll; a trajectory's outputs -- wrench, rotor speeds -- are checked as
well.)  Arguments are
checked before any work: a non-finite ``x0`` or gain, or a batch argument
of the wrong type or length, raises instead of running.

Submodules: ``closedloop`` (:class:`ClosedLoop`, :func:`closed_loop`),
``runs`` (:func:`simulate`, :func:`simulate_batch`, :func:`evaluate_cost`),
``results`` (:class:`SimulationResult`, :class:`CostResult`).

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
from .runs import evaluate_cost, simulate, simulate_batch

__all__ = ["simulate", "simulate_batch", "evaluate_cost", "SimulationResult", "CostResult",
           "ClosedLoop", "closed_loop", "clear_cache"]
