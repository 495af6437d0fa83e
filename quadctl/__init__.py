"""quadctl: quadrotor control-systems toolbox.

``import quadctl as qc`` gives the curated public API: the symbolic CasADi
model, control laws, compiled simulation, metrics, tuning and analysis.
"""

from .params import QuadrotorParams, PARAM_NAMES
from .model import QuadrotorModel, STATE_NAMES, DISTURBANCE_NAMES, mixer_matrix
from .controllers import (Controller, ControlLaw, Gains, DerivedLaw, gain, channel_gains,
                          PID, PIDGains, PID_PRESETS, SlidingMode, SMCGains, Backstepping,
                          BacksteppingGains, LyapunovTrace, StateFeedback, LinearController,
                          PositionController, PositionGains)
from .scenarios import Scenario, Reference, Constant, Step, SmoothStep, Sine, Disturbance
from .trajectories import (Trajectory, InfeasibleTrajectory, hover, steps, waypoints, circle,
                           figure_eight, helix)
from .costs import Cost
from .channels import Channel
from .stepresponse import stepinfo, StepInfo
from .tables import Table, compare
from .simulation import (simulate, simulate_batch, evaluate_cost, SimulationResult, CostResult,
                         closed_loop, ClosedLoop)
from .optimize import pso, apso, differential_evolution, OptimizeResult, plot_convergence
from .tuning import tune, TuningResult, GainSpace
from .plot import plot_response
from .tracking import tracking_metrics, tracking_table, plot_trajectory_3d, animate
from .linearization import linearize, channel_tf, as_iosystem
from .loop import loop_report, LoopReport
from .pidtuning import pidtune, PIDTuneResult
from .embedded import embedded_cost, embedded_table, EmbeddedCost
from .latex import to_latex
from .ccode import codegen, GeneratedCode
from .campaigns import (montecarlo, region_of_attraction, robust_tune, MonteCarloResult,
                        RegionOfAttraction, RobustTuning)

__version__ = "0.2.0.dev0"

__all__ = [
    "QuadrotorParams", "PARAM_NAMES", "Channel", "QuadrotorModel", "STATE_NAMES", "DISTURBANCE_NAMES",
    "mixer_matrix",
    "Controller", "ControlLaw", "Gains", "DerivedLaw", "gain", "channel_gains", "PID", "PIDGains", "PID_PRESETS",
    "SlidingMode", "SMCGains", "Backstepping", "BacksteppingGains", "LyapunovTrace",
    "StateFeedback", "LinearController", "PositionController", "PositionGains",
    "Scenario", "Reference", "Constant", "Step", "SmoothStep", "Sine", "Disturbance",
    "Trajectory", "InfeasibleTrajectory", "hover", "steps", "waypoints", "circle", "figure_eight",
    "helix",
    "Cost", "stepinfo", "StepInfo", "compare", "Table",
    "simulate", "simulate_batch", "evaluate_cost", "SimulationResult", "CostResult",
    "closed_loop", "ClosedLoop",
    "pso", "apso", "differential_evolution", "OptimizeResult", "plot_convergence",
    "tune", "TuningResult", "GainSpace", "plot_response",
    "tracking_metrics", "tracking_table", "plot_trajectory_3d", "animate",
    "linearize", "channel_tf", "as_iosystem", "loop_report", "LoopReport", "pidtune", "PIDTuneResult",
    "embedded_cost", "embedded_table", "EmbeddedCost", "to_latex", "codegen", "GeneratedCode",
    "montecarlo", "region_of_attraction", "robust_tune", "MonteCarloResult", "RegionOfAttraction",
    "RobustTuning",
]
