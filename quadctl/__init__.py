"""quadctl: quadrotor control-systems toolbox.

``import quadctl as qc`` gives the curated public API: the symbolic CasADi
model, control laws, compiled simulation, metrics, tuning and analysis.
"""

import importlib

# the core (model, laws, scenarios, simulation: numpy and CasADi) is imported
# with the package; the rest (trajectories, step metrics and tables,
# optimizers, python-control analysis, campaigns, plots, emitted code) on
# first use, so ``import quadctl`` stays fast
from .params import QuadrotorParams, PARAM_NAMES
from .model import QuadrotorModel, STATE_NAMES, DISTURBANCE_NAMES, mixer_matrix
from .controllers import (Controller, ControlLaw, Gains, DerivedLaw, gain, channel_gains,
                          PID, PIDGains, PID_PRESETS, SlidingMode, SMCGains, Backstepping,
                          BacksteppingGains, LyapunovTrace, StateFeedback, LinearController,
                          PositionController, PositionGains, Geometric, GeometricGains,
                          AdaptiveBackstepping, AdaptiveBacksteppingGains, IntegralSlidingMode,
                          IntegralSMCGains, NMPC, NMPCWeights)
from .scenarios import Scenario, Reference, Constant, Step, SmoothStep, Sine, Disturbance
from .costs import Cost
from .channels import Channel
from .simulation import (simulate, simulate_batch, evaluate_cost, input_response,
                         SimulationResult, CostResult, closed_loop, ClosedLoop, simulate_mpc)
from .airframes import Airframe, RotorLayout

_LAZY = {
    **dict.fromkeys(("Trajectory", "InfeasibleTrajectory", "hover", "steps", "waypoints",
                     "circle", "figure_eight", "helix"), "trajectories"),
    **dict.fromkeys(("stepinfo", "StepInfo"), "stepresponse"),
    **dict.fromkeys(("Table", "compare"), "tables"),
    **dict.fromkeys(("pso", "apso", "differential_evolution", "OptimizeResult",
                     "plot_convergence"), "optimize"),
    **dict.fromkeys(("tune", "TuningResult", "GainSpace"), "tuning"),
    "plot_response": "plot",
    **dict.fromkeys(("tracking_metrics", "tracking_table", "plot_trajectory_3d", "animate"),
                    "tracking"),
    **dict.fromkeys(("linearize", "channel_tf", "as_iosystem"), "linearization"),
    **dict.fromkeys(("loop_report", "LoopReport"), "loop"),
    **dict.fromkeys(("pidtune", "PIDTuneResult"), "pidtuning"),
    **dict.fromkeys(("embedded_cost", "embedded_table", "EmbeddedCost"), "embedded"),
    "to_latex": "latex",
    "DigitalLoop": "digital",
    **dict.fromkeys(("control_activity", "ControlActivity"), "activity"),
    **dict.fromkeys(("codegen", "GeneratedCode"), "ccode"),
    **dict.fromkeys(("montecarlo", "region_of_attraction", "robust_tune", "MonteCarloResult",
                     "RegionOfAttraction", "RobustTuning"), "campaigns"),
}
"""Public names imported on first use -> their module (PEP 562)."""


def __getattr__(name):
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'quadctl' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__version__ = "0.2.0.dev0"

__all__ = [
    "QuadrotorParams", "PARAM_NAMES", "Channel", "QuadrotorModel", "STATE_NAMES", "DISTURBANCE_NAMES",
    "mixer_matrix",
    "Controller", "ControlLaw", "Gains", "DerivedLaw", "gain", "channel_gains", "PID", "PIDGains", "PID_PRESETS",
    "SlidingMode", "SMCGains", "Backstepping", "BacksteppingGains", "LyapunovTrace",
    "StateFeedback", "LinearController", "PositionController", "PositionGains",
    "Geometric", "GeometricGains",
    "AdaptiveBackstepping", "AdaptiveBacksteppingGains", "IntegralSlidingMode", "IntegralSMCGains",
    "NMPC", "NMPCWeights",
    "Scenario", "Reference", "Constant", "Step", "SmoothStep", "Sine", "Disturbance",
    "Trajectory", "InfeasibleTrajectory", "hover", "steps", "waypoints", "circle", "figure_eight",
    "helix",
    "Cost", "stepinfo", "StepInfo", "compare", "Table",
    "simulate", "simulate_batch", "evaluate_cost", "input_response", "SimulationResult",
    "CostResult", "simulate_mpc", "Airframe", "RotorLayout",
    "closed_loop", "ClosedLoop",
    "pso", "apso", "differential_evolution", "OptimizeResult", "plot_convergence",
    "tune", "TuningResult", "GainSpace", "plot_response",
    "tracking_metrics", "tracking_table", "plot_trajectory_3d", "animate",
    "linearize", "channel_tf", "as_iosystem", "loop_report", "LoopReport", "pidtune", "PIDTuneResult",
    "embedded_cost", "embedded_table", "EmbeddedCost", "to_latex", "codegen", "GeneratedCode",
    "montecarlo", "region_of_attraction", "robust_tune", "MonteCarloResult", "RegionOfAttraction",
    "RobustTuning",
]
