"""Flying an NMPC with a Python loop over its samples (the path of ``scheme="full"``).

:func:`~quadctl.simulate` flies :class:`~quadctl.NMPC` with ``scheme="rti"``
inside the compiled closed loop (its QP solver, ``qrqp``, is a CasADi
Function the loop calls, and generates C).  IPOPT, the full solve's NLP
solver, runs only in CasADi's virtual machine and cannot be part of the
loop's generated C; :func:`simulate_mpc` flies either scheme the plain
way: at each sample the law reads the true state (the 12 states of eq
3.25), solves from the shifted previous solution, and the plant's RK4 step
integrates the held wrench over the period in steps of ``scenario.dt``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..controllers.mpc import NMPC
from ..model import QuadrotorModel
from .openloop import _step_function

__all__ = ["simulate_mpc", "MPCRun"]


@dataclass(frozen=True)
class MPCRun:
    """A flight of :func:`simulate_mpc`.

    Attributes
    ----------
    t : numpy.ndarray
        The samples [s], ``(n + 1,)``.
    x : numpy.ndarray
        The plant's states of eq 3.25 at the samples, ``(n + 1, 12)``.
    u : numpy.ndarray
        The wrench applied over each period, ``(n, 4)``.
    omega : numpy.ndarray
        The rotor speeds the wrench asks for [rad/s], ``(n, 4)``.
    solve_time : numpy.ndarray
        Wall time of each sample's solve [s], ``(n,)``.
    iterations : numpy.ndarray
        Solver iterations of each sample, ``(n,)``.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    omega: np.ndarray
    solve_time: np.ndarray
    iterations: np.ndarray

    def rmse(self, trajectory) -> dict:
        """RMSE per axis [m] of the samples against a trajectory (``x, y, z``)."""
        ref = np.array([np.asarray(trajectory(t), dtype=float).ravel()[:3] for t in self.t])
        pos = self.x[:, [8, 10, 6]]
        return {a: float(np.sqrt(np.mean((pos[:, i] - ref[:, i]) ** 2)))
                for i, a in enumerate("xyz")}


def simulate_mpc(model: QuadrotorModel, nmpc: NMPC, scenario, *, trajectory=None) -> MPCRun:
    """Fly an NMPC with a Python loop over its samples (see the module docstring).

    Parameters
    ----------
    model : QuadrotorModel
        The plant (and the design model: its parameters are what the law believes).
    nmpc : NMPC
        ``scheme="full"`` (IPOPT) or ``"rti"`` (the RTI Function, in CasADi's VM).
    scenario : Scenario
        Gives ``x0``, ``dt`` (a whole fraction of the NMPC's period) and
        ``t_final``.
    trajectory : Trajectory
        The reference, sampled over each horizon.

    Returns
    -------
    MPCRun
    """
    if not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
    if not isinstance(nmpc, NMPC):
        raise TypeError(f"nmpc must be an NMPC, got {type(nmpc).__name__}")
    if trajectory is None:
        raise ValueError("simulate_mpc needs trajectory= (the reference over each horizon)")
    Ts = nmpc.period
    sub = round(Ts / scenario.dt)
    if sub < 1 or abs(sub * scenario.dt - Ts) > 1e-9 * Ts:
        raise ValueError(f"scenario.dt ({scenario.dt:g} s) must divide the NMPC's period "
                         f"({Ts:g} s)")
    n = int(round(scenario.t_final / Ts))
    step = _step_function(model)
    p = model.params.to_vector()
    d = np.zeros(model.nd)
    x = model.to_integrated(scenario.initial_state()[None, :model.nx])[0]
    xs = [model.to_published(x[None, :])[0][:12]]
    w = lam = None
    us, om, times, its = [], [], [], []
    for j in range(n):
        x12 = xs[-1]
        yref = nmpc.trajectory_reference(trajectory, j * Ts)
        t0 = time.perf_counter()
        if w is None:
            w = nmpc.initial_guess(model, x12)
        if nmpc.scheme == "full":
            sol = nmpc.solve(model, x12, yref, w0=w)
            w = nmpc.shift(model, sol.w)
        else:
            sol = nmpc.rti(model, x12, yref, w, lam, shift=True)
            w, lam = sol.w, sol.lam
        times.append(time.perf_counter() - t0)
        its.append(sol.iterations)
        u = sol.u
        us.append(u)
        om.append(np.asarray(model.rotor_speeds(u, p), dtype=float).ravel())
        for _ in range(sub):
            x = np.asarray(step(x, u, u, d, d, scenario.dt, p)).ravel()
        xs.append(model.to_published(x[None, :])[0][:12])
    return MPCRun(t=np.arange(n + 1) * Ts, x=np.array(xs), u=np.array(us), omega=np.array(om),
                  solve_time=np.array(times), iterations=np.array(its))
