"""Beyond the thesis: which law holds up, measured rather than sampled.

Chapter 5 compares PID, sliding mode and backstepping at a handful of points
(three masses, two initial tilts).  :func:`section_beyond` measures instead,
for the three laws as the study reads them (:mod:`quadctl.thesis.readings`),
the variants the thesis's conclusion asks for, the geometric law on SE(3) and
nonlinear MPC (:data:`LAWS`; the NMPC, :func:`~quadctl.thesis.scenarios.study_nmpc`, is the one discrete
law: it flies in a :class:`~quadctl.DigitalLoop` at its rate, the others
continuously):

* the **success rate under uncertainty**: a Monte-Carlo campaign
  (:func:`~quadctl.campaigns.montecarlo`) over plant masses uniform in
  550-650 g and the inertia tensor of a mass spread +-10 % along each body
  axis (every sample a rigid body, :data:`UNCERTAINTY`) on the
  15-degree scenario, with its 95 % Wilson interval (rotor speeds
  unlimited, as the thesis simulates);
* the **largest recoverable tilt** (:func:`~quadctl.campaigns.region_of_attraction`):
  initial roll and pitch swept, hover at 3 m commanded to 4 m, with
  unlimited rotor speeds, with the rotor speeds limited to a thrust-to-weight ratio of 2
  (each rotor clipped), and with those limits and the saturation-aware laws
  (``saturation="priority"``: the wrench the law hands on is made feasible
  with attitude priority, for the derived laws and the geometric one; PID has
  no such option).  The NMPC's rotor limits
  are the bounds of its QP, from the parameters it believes: its limited run
  believes the plant's limits, so it is saturation-aware by construction and
  that one run fills both limited columns;
* **tuned for robustness**: the gains :func:`~quadctl.campaigns.robust_tune`
  finds for the expected cost over a sample of the mass and inertia range,
  started from the thesis's gains, against those gains (the NMPC's weights,
  :class:`~quadctl.NMPCWeights`, from their defaults, unless the budget says
  ``nmpc_tuned=False``: then its cells say why not).

One Table (``"beyond the thesis"``) and two figures (the recoverable tilts,
the success rates and the costs).  The budget follows the study's
(:data:`BUDGETS`): the quick run uses small samples and a coarse grid; the
NMPC, whose every sample solves a QP, may have fewer samples and a coarser
grid of its own (``nmpc_samples``, ``nmpc_angles``; the Table's caption says
so).

Examples
--------
>>> BUDGETS["quick"].roa_angles
(0.0, 30.0, 60.0, 80.0)
>>> sorted(UNCERTAINTY)
['inertia', 'mass']
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..campaigns import RegionOfAttraction, Uniform, montecarlo, robust_tune
from ..channels import ATTITUDE_ALTITUDE, channel
from ..controllers.adaptive import AdaptiveBackstepping, IntegralSlidingMode
from ..controllers.backstepping import Backstepping
from ..controllers.geometric import Geometric
from ..controllers.mpc import NMPCWeights
from ..controllers.pid import PID
from ..controllers.smc import SlidingMode
from ..params import QuadrotorParams
from ..simulation import evaluate_cost
from ..tables import Table
from .scenarios import (NMPC_RATE, REALISTIC_OMEGA_MAX, study_nmpc,
                        study_scenario, thesis_model)
from .study import Block, Section, StudyConfig, _reading_options

__all__ = ["section_beyond", "BeyondSection", "BeyondBudget", "BUDGETS", "UNCERTAINTY",
           "LAWS", "ACTUATORS"]

UNCERTAINTY = {"mass": Uniform(0.55, 0.65), "inertia": Uniform(-0.1, 0.1, relative=True)}
"""The plant uncertainty of the campaign and of the robust tuning: mass
550-650 g (the thesis's range) and the inertia tensor of a mass spread
+-10 % along each body axis (``"inertia"`` of
:func:`~quadctl.campaigns.montecarlo`: ``Ixx``, ``Iyy``, ``Izz`` each
within +-10 %, every sample a rigid body; drawn one by one they would
break the triangle inequality in about 2 % of the samples)."""

LAWS = ("PID", "Sliding mode", "Backstepping", "Integral sliding mode",
        "Adaptive backstepping", "Geometric (SE(3))", "NMPC")
"""The laws of the section, in the order of its rows: the thesis's three (as the study
reads them); the variants its conclusion asks for, which estimate or integrate away the
uncertainty (:class:`~quadctl.IntegralSlidingMode`, :class:`~quadctl.AdaptiveBackstepping`
at the wrench level, with Table 5.15's and Table 5.10's gains); the geometric tracking
law on SE(3) that open simulators ship as their default (:class:`~quadctl.Geometric`,
RotorPy's gains); and nonlinear MPC (:class:`~quadctl.NMPC`, the real-time iteration with
its default weights, :func:`~quadctl.thesis.scenarios.study_nmpc`), the one discrete law: it runs in a
:class:`~quadctl.DigitalLoop` at its own rate, the others continuously."""

T_FINAL = 15.0
"""The length of every run of the section [s] (the study's evaluation runs')."""

ACTUATORS = ("unlimited", "limited", "limited, saturation-aware")
"""The actuator models of the region of attraction (columns of the Table):
rotor speeds unlimited (each rotor still at least 0: the campaign's plant,
with the thesis's unlimited actuators but no negative thrust), limited to a
thrust-to-weight ratio of 2 with each rotor clipped, and limited with the
saturation-aware laws."""


@dataclass(frozen=True)
class BeyondBudget:
    """Sample sizes of the section.

    Attributes
    ----------
    mc_samples : int
        Monte-Carlo samples per law.
    roa_angles : tuple of float
        Initial roll and pitch angles of the grid [deg].
    tune_samples : int
        Plants the robust tuning averages over.
    tune_budget : tuple of int
        ``(popsize, maxiter)`` of each robust tuning (APSO).
    nmpc_samples : int, optional
        Monte-Carlo samples of the NMPC (default ``mc_samples``).
    nmpc_angles : tuple of float, optional
        The NMPC's grid of initial roll and pitch [deg] (default ``roa_angles``).
    nmpc_tuned : bool
        Tune the NMPC's weights for robustness too (default True); False: its two
        robust-gains cells say why not.
    """

    mc_samples: int
    roa_angles: tuple
    tune_samples: int
    tune_budget: tuple
    nmpc_samples: int | None = None
    nmpc_angles: tuple | None = None
    nmpc_tuned: bool = True


BUDGETS = {
    "quick": BeyondBudget(8, (0.0, 30.0, 60.0, 80.0), 2, (4, 2)),
    "full": BeyondBudget(200, tuple(float(a) for a in range(0, 86, 5)), 8, (12, 10),
                         nmpc_angles=tuple(float(a) for a in range(0, 81, 10)),
                         nmpc_tuned=False),
}
"""The quick and the full budget of :func:`section_beyond`.  The full one flies the
NMPC (a QP at each of its samples: about 0.07-0.15 s of compiled loop a run, against a
few milliseconds for the other laws) on the same 200 plants as the others (the same
seed and size draw the same plants), on a grid of 10° (81 points instead of 324), and
does not tune its weights (APSO 12 x 10 on 8 plants would be 960 runs, against 362 for
the rest of its row); the quick one flies it as the others."""


@dataclass(frozen=True, kw_only=True)
class BeyondSection(Section):
    """The beyond-the-thesis section.

    Attributes
    ----------
    campaigns : dict
        Law -> :class:`~quadctl.campaigns.MonteCarloResult` (thesis gains).
    roa : RegionOfAttraction
        Labels ``"<law>, <actuators>"`` (:data:`ACTUATORS`) of the laws on the
        grid ``roa_angles``.
    regions : tuple of RegionOfAttraction
        Every grid of the section: ``roa``, then the NMPC's when it has its own
        (``nmpc_angles``).
    robust : dict
        Law -> :class:`~quadctl.campaigns.RobustTuning` (the laws tuned).
    """

    campaigns: dict = field(default_factory=dict)
    roa: object = None
    regions: tuple = ()
    robust: dict = field(default_factory=dict)


def _laws(readings):
    """Law -> (thesis-gains controller, saturation-aware one or None, voltage level?): the
    readings the study flies (:func:`~quadctl.thesis.study.flown_readings`), the
    backstepping with its reading's ``A5``.  (Its plant is this section's own,
    :func:`_model`: rotors at least 0, with or without the speed limits.)"""
    from .study import flown_readings

    opts, flown = _reading_options(readings), flown_readings(readings)
    smc, bs = opts["smc"], opts["backstepping"]
    bs_ctrl = flown["backstepping"].controller()
    voltage = flown["backstepping"].plant_options()["actuation"] == "voltage"
    every = {"PID": (PID.preset("apso", **opts["pid"]), None, False),
            "Sliding mode": (SlidingMode(**smc), SlidingMode(**smc, saturation="priority"),
                             False),
            "Backstepping": (bs_ctrl, Backstepping(gains=bs_ctrl.gains, **bs,
                                                   saturation="priority"), voltage),
            "Integral sliding mode": (IntegralSlidingMode(),
                                      IntegralSlidingMode(saturation="priority"), False),
            "Adaptive backstepping": (AdaptiveBackstepping(),
                                      AdaptiveBackstepping(saturation="priority"), False),
            "Geometric (SE(3))": (Geometric(), Geometric(saturation="priority"), False),
            # saturation-aware by construction: its QP bounds the rotor speeds by the
            # limits it believes (its "limited" run believes the plant's)
            "NMPC": (study_nmpc(), None, False)}
    return {law: every[law] for law in LAWS}


def _flown(ctrl, scenario):
    """The scenario a law flies: a discrete law (the NMPC) in its own
    :class:`~quadctl.DigitalLoop` (sampled at its rate, held between samples)."""
    if ctrl.discrete_law and scenario.control is None:
        return scenario.replace(control=ctrl.digital_loop())
    return scenario


def _model(voltage, params=None):
    """The plant: every rotor clipped to its limits (none by default), or voltage-driven
    with the supply clipped to the voltages of those limits (0 V at least: the same
    plant with and without the speed limits, so the section does not fly the
    backstepping reading's unbounded supply, which would ignore them)."""
    return thesis_model(params, actuation="voltage" if voltage else "wrench")


_NOT_TUNED = ("a5_1", "a5_2", "a5_3", "a5_4", "mass_min", "mass_max", "force_max",
              "torque_max", "projection_layer")
"""Adaptive backstepping's numbers that are not gains to tune: the projection's stated
bounds and layer, and A5, which the wrench level does not use."""


def _space(ctrl, law):
    """Every gain, within a factor 3 of the thesis's value (log scale); for adaptive
    backstepping, not its stated bounds (:data:`_NOT_TUNED`)."""
    skip = _NOT_TUNED if isinstance(ctrl, AdaptiveBackstepping) else ()
    space = {}
    for n in ctrl.gains_type.names():
        if n in skip:
            continue
        v = float(getattr(ctrl.gains, n))
        if v > 0:
            space[n] = (v / 3.0, v * 3.0, "log")
    return space


def _ci(mc):
    lo, hi = mc.confidence_interval(0.95)
    return f"{100 * mc.success_rate:.0f} [{100 * lo:.0f}, {100 * hi:.0f}]"


def _grid(angles):
    """``0..85 in steps of 5`` for an even grid, else the list."""
    a = np.asarray(angles, float)
    d = np.diff(a)
    if len(a) > 2 and np.allclose(d, d[0]):
        return f"{a[0]:g}..{a[-1]:g}° in steps of {d[0]:g}°"
    return ", ".join(f"{v:g}" for v in a) + "°"


def _mean_cost(mc):
    """The campaign's mean cost, or which share of its plants diverged (never inf)."""
    c = np.asarray(mc.cost, dtype=float)
    bad = int(np.count_nonzero(~np.isfinite(c)))
    return float(np.mean(c)) if bad == 0 else f"unstable on {bad} of {len(c)} plants"


def _tilt(a):
    return "none" if not math.isfinite(a) else f"{a:.0f}"


def section_beyond(config: StudyConfig | None = None, *, readings=None,
                   progress=None) -> BeyondSection:
    """Beyond the thesis: success rate under uncertainty, recoverable tilt, robust gains.

    Parameters
    ----------
    config : StudyConfig, optional
        ``quick``: :data:`BUDGETS` ``["quick"]`` (else ``["full"]``); its
        ``seed`` seeds the samples and the tunings, its ``jobs`` the threads.
    readings : Mapping, optional
        Law (``"pid"``, ``"backstepping"``, ``"smc"``) -> the options of its
        reading, as :func:`~quadctl.thesis.study.section_comparison`.
    progress : bool or quadctl._progress.Progress, optional

    Returns
    -------
    BeyondSection
        Table ``"beyond the thesis"``; figures ``"Beyond: recoverable tilt"``
        and ``"Beyond: success and cost"``.

    Examples
    --------
    >>> s = section_beyond(StudyConfig.make(quick=True))            # doctest: +SKIP
    >>> print(s.tables["beyond the thesis"].to_markdown())          # doctest: +SKIP
    """
    from .._progress import Progress
    from ..tuning import GainSpace

    cfg = config or StudyConfig()
    log = Progress.of(progress, "quadctl reproduce")
    budget = BUDGETS["quick" if cfg.quick else "full"]
    jobs = cfg.jobs
    limited = QuadrotorParams(omega_max=REALISTIC_OMEGA_MAX)
    laws = _laws(readings)
    # the comparison's scenarios, models and laws: their compiled closed loops are shared
    scenario = study_scenario(15, t_final=T_FINAL)
    template = study_scenario(0.0, name="level, z 3 -> 4 m", t_final=T_FINAL)

    def samples(ctrl):
        return (budget.nmpc_samples or budget.mc_samples) if ctrl.discrete_law \
            else budget.mc_samples

    # success rate under uncertainty (thesis gains, rotor speeds unlimited)
    campaigns = {}
    for law, (ctrl, _, voltage) in laws.items():
        campaigns[law] = montecarlo(_model(voltage), ctrl, _flown(ctrl, scenario),
                                    samples(ctrl), params=UNCERTAINTY, rng=cfg.seed,
                                    workers=jobs, metrics=(), rotor=False, label=law)
    log.write("beyond the thesis: " + ", ".join(
        f"{law} {100 * mc.success_rate:.0f} % of {mc.n}" for law, mc in campaigns.items())
        + " plants recover")

    # largest recoverable tilt: one region per grid (the NMPC's may be coarser)
    grids = {}
    for law, (ctrl, sat, voltage) in laws.items():
        angles = tuple(budget.nmpc_angles or budget.roa_angles) if ctrl.discrete_law \
            else tuple(budget.roa_angles)
        grid = grids.setdefault(angles, {})
        grid[f"{law}, unlimited"] = (_model(voltage), ctrl)
        if ctrl.discrete_law:
            # the NMPC always knows its rotor limits (the bounds of its QP, from the
            # parameters it believes): limited, it believes the plant's, and that run is
            # also its saturation-aware one
            grid[f"{law}, limited"] = (_model(voltage, limited), ctrl)
            continue
        grid[f"{law}, limited"] = (_model(voltage), ctrl, limited)
        if sat is not None:  # the law knows its rotors' limits: they are its parameters
            grid[f"{law}, limited, saturation-aware"] = (_model(voltage, limited), sat)
    regions = tuple(_region(grid, angles, template, jobs) for angles, grid in grids.items())
    roa = regions[0]
    tilts = {lab: r.largest_tilt(lab) for r in regions for lab in r.labels}
    for law, (ctrl, _, _) in laws.items():
        if ctrl.discrete_law:  # one run, both limited columns
            tilts[f"{law}, limited, saturation-aware"] = tilts[f"{law}, limited"]
    log.write("beyond the thesis: largest recoverable tilt " + ", ".join(
        f"{lab} {_tilt(a)}°" for lab, a in tilts.items()))

    # tuned for robustness: expected cost over a sample of the range, from the thesis's gains
    robust = {}
    pop, iters = budget.tune_budget
    tuned = {law: entry for law, entry in laws.items()
             if budget.nmpc_tuned or not entry[0].discrete_law}
    for law, (ctrl, _, voltage) in tuned.items():
        sample = montecarlo(_model(voltage), ctrl, _flown(ctrl, scenario),
                            budget.tune_samples, params=UNCERTAINTY, rng=cfg.seed + 1,
                            workers=jobs, metrics=(), rotor=False)
        space = GainSpace(_space(ctrl, law))
        x0 = space.from_gains([[getattr(ctrl.gains, n) for n in space.names]])[0]
        robust[law] = robust_tune(sample, space, objective="mean", popsize=pop, maxiter=iters,
                                  rng=cfg.seed, workers=jobs, x0=x0)
    # the robust gains on the campaign's plants
    validated = {}
    for law, (ctrl, _, voltage) in tuned.items():
        validated[law] = montecarlo(_model(voltage),
                                    ctrl.with_gains(robust[law].gains), _flown(ctrl, scenario),
                                    samples(ctrl), params=UNCERTAINTY, rng=cfg.seed,
                                    workers=jobs, metrics=(), rotor=False, label=law)

    nm_runs = (budget.nmpc_samples or budget.mc_samples) \
        + 2 * len(budget.nmpc_angles or budget.roa_angles) ** 2
    tune_runs = pop * iters * budget.tune_samples
    untuned = (f"not tuned: APSO {pop} x {iters} over its {len(NMPCWeights.names())} weights "
               f"on {budget.tune_samples} plants is {tune_runs} closed-loop runs of the NMPC "
               f"(a QP at each of its samples), against {nm_runs} for the rest of its row")
    untuned_cell = f"not tuned: {tune_runs} runs (caption)"
    rows = []
    for law in laws:
        mc, val = campaigns[law], validated.get(law)
        rows.append([law, _ci(mc), *[_tilt(tilts.get(f"{law}, {a}", math.nan))
                                     if f"{law}, {a}" in tilts else "—" for a in ACTUATORS],
                     _mean_cost(mc), untuned_cell if val is None else _mean_cost(val),
                     untuned_cell if val is None else _ci(val)])
    table = Table(
        ["law", "success, thesis gains (%) [95 % CI]",
         *[f"largest tilt, {a} (deg)" for a in ACTUATORS],
         "mean cost, thesis gains", "mean cost, robust gains", "success, robust gains (%)"],
        rows, title="Beyond the thesis: which law works where",
        caption=(f"Success: {budget.mc_samples} plants (mass 550-650 g, the mass's spread "
                 f"along each body axis +-10 %: Ixx, Iyy, Izz within +-10 %), the 15° "
                 f"scenario ({T_FINAL:g} s), rotor speeds unlimited; a run succeeds when "
                 f"it does not diverge and every channel ends in its 2 % band; 95 % Wilson "
                 f"interval. Largest tilt: every initial roll and pitch up to the angle on "
                 f"the grid ({_grid(budget.roa_angles)}) recovers (yaw 0, hover at 3 m commanded "
                 f"to 4 m, {T_FINAL:g} s); unlimited: no upper rotor-speed limit (each rotor at "
                 f"least 0); limited: rotor speeds in [0, {REALISTIC_OMEGA_MAX}] rad/s "
                 f"(thrust-to-weight 2); saturation-aware: saturation='priority' (torques "
                 f"kept, collective thrust moved into range, from the rotor limits the law "
                 f"believes). Robust gains: APSO ({pop} x {iters}) on the mean eq 5.1 cost "
                 f"over {budget.tune_samples} plants of the same range, started from the "
                 f"thesis's gains (each within a factor 3); costs on the campaign's plants. "
                 f"The geometric law's 'thesis gains' are RotorPy's defaults (the thesis "
                 f"has no such law).{_nmpc_caption(laws, budget, untuned)}"),
        fmt=[None, None, None, None, None, ".4g", ".4g", None])
    figures = {"Beyond: recoverable tilt": _tilt_figure(tilts),
               "Beyond: success and cost": _success_figure(campaigns, validated)}
    text = (
        "Chapter 5 compares its three laws at a few points. Here each is measured over a "
        "range: the share of plants in the thesis's mass range (and +-10 % inertia) it "
        "recovers on, the largest initial tilt it recovers from with unlimited and with "
        "rotor-limited actuators, and what tuning for the whole mass range (rather than at "
        "one mass) gains. The saturation-aware laws hand on only a wrench the rotors can "
        "deliver, with attitude priority: with every rotor clipped, the collective thrust "
        "a tilted vehicle asks for (more than twice the weight beyond 45° of combined "
        "tilt) uses up the rotors and leaves no torque to level it; kept torques level it "
        "first.")
    zi = thesis_model().state_names.index("z")
    offsets = {law: float(np.median(np.abs(mc.final_state[:, zi] - 4.0)))
               for law, mc in campaigns.items()}
    text += (" The thesis's conclusion asks for laws that estimate the uncertainty: the "
             "integral sliding mode (an integral sliding surface) and adaptive backstepping "
             "(Lyapunov estimates of the mass and of constant forces and torques, projected "
             "onto stated bounds; the wrench level) are its answers. The geometric law (Lee, "
             "Leok and McClamroch 2010, with RotorPy's gains) is the reference researchers "
             "compare with today; it flies position and yaw, so it also holds x and y at 0 "
             "(its saturation-aware form hands on the attitude-priority wrench, as the "
             "derived laws' does).")
    if "NMPC" in laws:
        nm = laws["NMPC"][0]
        text += (f" Nonlinear MPC (the real-time iteration, {nm.horizon} samples at "
                 f"{nm.rate:g} Hz) predicts the 12 states with the nominal model and keeps "
                 "every predicted rotor speed within the limits it believes: saturation-aware "
                 "by construction. It is the one law that is sampled (a digital loop at its "
                 "rate); the others run continuously.")
    text += (" Under uncertainty the laws believe the nominal 650 g: a lighter or heavier "
             "plant is a constant vertical force they do not know. The PID's integral removes "
             "it (slowly), the sliding mode's switching term rejects it (it is smaller than the "
             "switching gain), the integral sliding mode and adaptive backstepping are built "
             "to remove it, backstepping and the geometric law have neither and settle "
             "off 4 m"
             + (", and so does the NMPC: its prediction model's mass is the nominal one "
                "and it has no integral action, so it settles where its feedback on the "
                "altitude error makes up the weight it does not know (above 4 m on a "
                "lighter plant)" if "NMPC" in laws else "")
             + ". The median final "
             "altitude error over the campaign's plants: " + ", ".join(
                 f"{law} {1000 * v:.1f} mm" for law, v in offsets.items())
             + " (the 2 % band is 20 mm).")
    if "NMPC" in campaigns:
        mc = campaigns["NMPC"]
        off = {c: k for c, (k, _, _) in (mc.failures or {}).items() if k}
        text += (f" Of the NMPC's {mc.n} plants {int(np.sum(mc.diverged))} diverge and "
                 f"{int(np.sum(~mc.success & ~mc.diverged))} end off a band ("
                 + (", ".join(f"{c}: {k}" for c, k in off.items()) or "none") + ").")
    content = (Block("text", text), Block("table", "beyond the thesis"),
               Block("figure", "Beyond: recoverable tilt"),
               Block("figure", "Beyond: success and cost"))
    findings = {"success_rate": {law: mc.success_rate for law, mc in campaigns.items()},
                "largest_tilt": tilts, "altitude_offset": offsets,
                "robust_cost": {law: (rt.initial_value, rt.value) for law, rt in robust.items()}}
    return BeyondSection(key="beyond", title="Beyond the thesis: which law works where",
                         content=content, tables={"beyond the thesis": table},
                         figures=figures, findings=findings, campaigns=campaigns, roa=roa,
                         regions=regions, robust=robust)


def _nmpc_caption(laws, budget, untuned) -> str:
    """The caption's sentences on the NMPC (empty without it)."""
    if "NMPC" not in laws:
        return ""
    nm = laws["NMPC"][0]
    out = (f" NMPC: the real-time iteration (one QP per sample) with its default weights "
           f"(they stand in for 'thesis gains'), {nm.horizon} samples at {nm.rate:g} Hz "
           f"({nm.horizon / nm.rate:g} s ahead); the one discrete law: it runs in a digital "
           f"loop at {nm.rate:g} Hz (sampled, held, no delay) while the others run "
           f"continuously; it predicts with the nominal parameters, without integral "
           f"action. Its rotor limits are the bounds of its QP, from the parameters it "
           f"believes: rotor speeds only >= 0 in the success runs and the unlimited "
           f"column; its limited run believes the plant's limits, so it is saturation-aware "
           f"by construction and both limited columns show that one run.")
    if budget.nmpc_samples and budget.nmpc_samples != budget.mc_samples:
        out += f" Its success: {budget.nmpc_samples} plants."
    if budget.nmpc_angles and tuple(budget.nmpc_angles) != tuple(budget.roa_angles):
        out += f" Its largest tilt: on the grid {_grid(budget.nmpc_angles)}."
    if not budget.nmpc_tuned:
        out += f" Its robust gains: {untuned}."
    return out


def _region(grid, angles, template, workers) -> RegionOfAttraction:
    """:func:`~quadctl.campaigns.region_of_attraction` of the laws of ``grid`` over
    the square grid of initial roll and pitch ``angles`` [deg], in one batch per law.

    Every point of a law's grid runs on the same plant: only its initial state
    differs, so the batch is the law's closed loop specialized to those numbers
    (:func:`~quadctl.evaluate_cost` with ``specialize=True``, rolled in SIMD
    lanes) instead of the campaign loop, which takes the plant parameters as
    inputs.  A point recovers as in a campaign with the default tolerance
    (:func:`~quadctl.campaigns.montecarlo`): the run does not diverge and
    every channel (roll, pitch, yaw, altitude) ends within its settling band
    of its reference, ``max(0.02 |change|, 0.01)`` (rad, m).

    A discrete law (the NMPC) runs in its digital loop through the campaign
    loop itself (:func:`~quadctl.campaigns.montecarlo` with the grid as the
    given initial states): its cost is the QP of every sample, not the loop,
    and the campaign's compiled loop is the one its Monte Carlo and its tuning
    already built (a specialized one would be another build of its C).
    """
    a = np.asarray(angles, dtype=float)
    pitch, roll = np.meshgrid(np.radians(a), np.radians(a), indexing="ij")
    chans = [channel(c).index for c in ATTITUDE_ALTITUDE]
    rec, div, cost, sat = {}, {}, {}, {}
    for lab, entry in grid.items():
        model, ctrl, params = (*entry, None)[:3]
        sc = _flown(ctrl, template if params is None else template.replace(params=params))
        if ctrl.discrete_law:
            mc = montecarlo(model, ctrl, sc, pitch.size, x0={channel("pitch").state: pitch.ravel(),
                                                             channel("roll").state: roll.ravel()},
                            rng=0, workers=workers, metrics=(), rotor=False, label=lab)
            rec[lab], div[lab] = mc.success.reshape(pitch.shape), mc.diverged.reshape(pitch.shape)
            cost[lab] = mc.cost.reshape(pitch.shape)
            sat[lab] = np.full(pitch.shape, np.nan)
            continue
        X0 = np.tile(np.asarray(sc.initial_state(), dtype=float), (pitch.size, 1))
        X0[:, channel("pitch").index] = pitch.ravel()
        X0[:, channel("roll").index] = roll.ravel()
        r = evaluate_cost(model, ctrl, sc, x0=X0, specialize=True, workers=workers)
        y0 = X0[:, chans]
        t_end = sc.n_steps * sc.dt
        yf = np.array([float(sc.references[channel(c).state](t_end)) for c in ATTITUDE_ALTITUDE])
        tol = np.maximum(0.02 * np.abs(yf - y0), 0.01)
        ok = ~r.diverged & np.all(np.abs(yf - r.final_state[:, chans]) <= tol, axis=1)
        rec[lab], div[lab] = ok.reshape(pitch.shape), r.diverged.reshape(pitch.shape)
        cost[lab] = r.cost.reshape(pitch.shape)
        sat[lab] = np.full(pitch.shape, np.nan)  # not measured (rotor statistics off)
    return RegionOfAttraction(labels=tuple(grid), roll=a.copy(), pitch=a.copy(), others={},
                              recovered=rec, diverged=div, cost=cost, saturated_fraction=sat,
                              scenario=template.name)


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


def _ticks(laws):
    """The laws' tick labels: the NMPC's with its rate (the one sampled law)."""
    return [f"NMPC ({NMPC_RATE:g} Hz)" if law == "NMPC" else law for law in laws]


def _tilt_figure(tilts):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.0, 3.9))
    w = 0.8 / len(ACTUATORS)
    for j, act in enumerate(ACTUATORS):
        vals = [tilts.get(f"{law}, {act}", math.nan) for law in LAWS]
        xs = np.arange(len(LAWS)) + (j - (len(ACTUATORS) - 1) / 2) * w
        h = [0.0 if not math.isfinite(v) else v for v in vals]
        bars = ax.bar(xs, h, w, label=act)
        for b, v, lab in zip(bars, vals, LAWS):
            if f"{lab}, {act}" not in tilts:
                ax.text(b.get_x() + w / 2, 1, "n/a", ha="center", va="bottom",
                        fontsize="x-small")
            elif lab == "NMPC" and act == ACTUATORS[-1]:  # its limited run, shown again
                ax.text(b.get_x() + w / 2, b.get_height() + 1, "=", ha="center",
                        va="bottom", fontsize="x-small")
    ax.set_xticks(np.arange(len(LAWS)), _ticks(LAWS), rotation=15, ha="right",
                  fontsize="small")
    ax.set_ylabel("largest recoverable tilt [deg]")
    ax.set_ylim(0, 110)
    ax.set_yticks(range(0, 91, 15))
    ax.legend(fontsize="small", loc="upper center", ncol=len(ACTUATORS))
    ax.set_title("Region of attraction: initial roll and pitch recovered from")
    fig.tight_layout()
    return fig


def _success_figure(campaigns, validated):
    plt = _pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11.0, 4.2))
    xs = np.arange(len(LAWS))
    for off, res, lab, col in ((-0.2, campaigns, "thesis gains", "C0"),
                               (0.2, validated, "robust gains", "C1")):
        have = [i for i, law in enumerate(LAWS) if law in res]   # the NMPC may be untuned
        for i in sorted(set(range(len(LAWS))) - set(have)):
            a1.text(xs[i] + off, 1, "not tuned", rotation=90, ha="center", va="bottom",
                    fontsize="x-small")
        if not have:
            continue
        rate = np.array([100 * res[LAWS[i]].success_rate for i in have])
        ci = np.array([res[LAWS[i]].confidence_interval(0.95) for i in have]) * 100
        a1.bar(xs[have] + off, rate, 0.4, yerr=[rate - ci[:, 0], ci[:, 1] - rate], capsize=3,
               label=lab, color=col)
        cost = [np.asarray(res[LAWS[i]].cost, float) for i in have]
        box = a2.boxplot([c[np.isfinite(c)] if np.isfinite(c).any() else [np.nan]
                          for c in cost], positions=xs[have] + off, widths=0.35,
                         patch_artist=True, manage_ticks=False)
        for patch in box["boxes"]:
            patch.set_facecolor(col)
            patch.set_alpha(0.6)
    a1.set_xticks(xs, _ticks(LAWS), rotation=25, ha="right", fontsize="small")
    a1.set_ylabel("success rate [%] (95 % CI)")
    a1.set_ylim(0, 125)
    a1.set_yticks(range(0, 101, 20))
    a1.legend(fontsize="small", loc="upper center", ncol=2)
    a2.set_xticks(xs, _ticks(LAWS), rotation=25, ha="right", fontsize="small")
    a2.set_yscale("log")
    a2.set_ylabel("cost (eq 5.1)")
    a2.set_title("per plant: thesis gains (blue), robust gains (orange)", fontsize="small")
    fig.suptitle("Mass 550-650 g, inertia +-10 %: success and cost", fontsize="medium")
    fig.tight_layout()
    return fig
