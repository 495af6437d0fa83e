"""The chapter-5 scenarios, with the disturbances the thesis leaves unspecified.

The thesis applies "external disturbances" on the altitude at 5 s and on the
roll angle at 7 s (section 5.3's 15-degree run) and on the altitude at 7 s
(section 5.2's 15-degree run) without giving their size, shape or
direction; its 55-degree runs state none (the captions of Figures 5.13-5.16,
section 5.2's: "Without Disturbances").  Which run, disturbed or not, each
table set follows, and where the disturbances act (the onsets as stated or
the other section's, their direction, pulse or step), are readings scored by
the reading study (:data:`quadctl.thesis.readings.READING_SPACE`: ``run``,
``disturbances``, and :data:`quadctl.thesis.readings.PLACEMENT` for the
disturbed readings).

**What is assumed here** (quadctl's, none of it the thesis's, and none of it
sized from a published table):

* the size: a gust that changes the rotors' thrust by :data:`GUST_FRACTION`
  (10 %) of their hover thrust.  On the altitude that is 10 % of the weight
  on all four rotors, :data:`Z_FORCE` = ``-0.1 m g`` = -0.638 N (downward
  by default); on the roll it is 10 % of one rotor's hover thrust at the
  arm, :data:`ROLL_TORQUE` = ``0.1 (m g / 4) l`` = 0.0367 N m (positive
  roll by default).  10 % is a round, stated fraction, the same for both
  channels and every controller; it is not fitted to any entry.  (The
  sizes used before, 0.25 N and 0.001 N m, were derived from Tables 5.9
  and 5.11 themselves: :func:`quadctl.thesis.readings.estimate_disturbances`
  still measures what the tables would imply, for the report, but no size
  used in a run comes from it.)
* the shape: a rectangular pulse of :data:`PULSE` (0.2 s), or a step that
  persists to the end of the run (the ``shape`` reading);
* the direction: the sign of the force and torque (the ``z_sign`` and
  ``roll_sign`` readings; default down, and positive roll, the side the
  15-degree runs start from).

The reproduction's readings (:data:`quadctl.thesis.readings.REPRODUCTION`)
follow undisturbed runs (the ranking decides; see the report's reading
tables), so these sizes enter the figures of the disturbed runs and the
disturbed readings, no table of the reproduction.

Every study scenario carries both disturbance slots (with zero magnitude
where a scenario has none), so all scenarios share one compiled closed loop
per controller.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..controllers.mpc import NMPC
from ..params import QuadrotorParams
from ..scenarios import Disturbance, Scenario

__all__ = ["NMPC_HORIZON", "NMPC_RATE", "study_nmpc", "GUST_FRACTION", "Z_FORCE", "ROLL_TORQUE",
           "PULSE", "REALISTIC_OMEGA_MAX", "THESIS_PARAMS",
           "thesis_model", "study_scenario"]

THESIS_PARAMS = QuadrotorParams(omega_max=math.inf)
"""Table 3.1 as the thesis simulates it: ideal rotors (no speed limit; quadctl's
default airframe has one)."""


def thesis_model(params=None, **options):
    """The model the thesis simulates, pinned: ``fidelity="thesis"`` (Euler rates
    taken as body rates, eqs 3.31-3.35), the "+" frame, no motor lag, no
    aerodynamics, Table 3.1 with ideal rotors unless ``params`` says otherwise.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Default :data:`THESIS_PARAMS`.
    **options
        Other :class:`~quadctl.model.QuadrotorModel` options (``actuation``,
        ``ideal_actuators``...).

    Returns
    -------
    QuadrotorModel

    Examples
    --------
    >>> thesis_model().fidelity, thesis_model().params.omega_max
    ('thesis', inf)
    """
    from ..model import QuadrotorModel

    options.setdefault("fidelity", "thesis")
    options.setdefault("motor_lag", False)
    return QuadrotorModel(THESIS_PARAMS if params is None else params, **options)


_P = THESIS_PARAMS
GUST_FRACTION = 0.1
"""Size of the assumed disturbances as a fraction of the hover thrust (module
docstring): a stated round number, not fitted to the tables."""
Z_FORCE = -GUST_FRACTION * _P.mass * _P.g
"""Altitude disturbance [N]: 10 % of the weight, downward (-0.1 m g = -0.638 N;
an assumption, module docstring)."""
ROLL_TORQUE = GUST_FRACTION * (_P.mass * _P.g / 4.0) * _P.arm_length
"""Roll disturbance [N m]: 10 % of one rotor's hover thrust at the arm
(0.1 (m g / 4) l = 0.0367 N m; an assumption, module docstring)."""
PULSE = 0.2
"""Disturbance duration [s] of the pulses (an assumption; ``step=True``: to the end)."""
REALISTIC_OMEGA_MAX = round((2.0 ** 0.5) * _P.hover_speed)
"""Rotor speed limit [rad/s] of the "realistic actuators" runs: a thrust-to-weight
ratio of 2, i.e. sqrt(2) times the hover speed (about 319 rad/s, 3050 rpm)."""


def study_scenario(angle_deg: float, *, z_dist_at=None, roll_dist_at=None, mass=None,
                   params=None, t_final: float = 15.0, name=None, z_force=None,
                   roll_torque=None, step: bool = False,
                   sample_and_hold: bool = False) -> Scenario:
    """The thesis's tilt scenario (angles -> 0, z 3 -> 4 m) with optional
    disturbance pulses and a plant mass.

    Parameters
    ----------
    angle_deg : float
        Initial roll, pitch and yaw [deg].
    z_dist_at, roll_dist_at : float, optional
        Onset times [s] of the altitude and roll disturbance pulses.
    mass : float, optional
        Plant mass [kg] (the controllers keep the nominal 0.65 kg).
    params : QuadrotorParams, optional
        Other plant parameters (e.g. rotor-speed limits); ``mass`` overrides.
    t_final : float
    name : str, optional
    z_force, roll_torque : float, optional
        Signed sizes [N], [N m] (default :data:`Z_FORCE`, :data:`ROLL_TORQUE`).
    step : bool
        Steps from the onsets to the end of the run instead of
        :data:`PULSE`-long pulses.
    sample_and_hold : bool
        The law as a digital controller at ``1/dt`` (zero-order hold), see
        :class:`~quadctl.scenarios.Scenario`.

    Returns
    -------
    Scenario
    """
    p = params
    if mass is not None:
        p = (p or THESIS_PARAMS).replace(mass=mass)
    fz = Z_FORCE if z_force is None else float(z_force)
    tx = ROLL_TORQUE if roll_torque is None else float(roll_torque)
    length = math.inf if step else PULSE
    dz = Disturbance("fz", fz if z_dist_at is not None else 0.0,
                     start=z_dist_at if z_dist_at is not None else 0.0, duration=length)
    dr = Disturbance("tx", tx if roll_dist_at is not None else 0.0,
                     start=roll_dist_at if roll_dist_at is not None else 0.0, duration=length)
    parts = [f"{angle_deg:g} deg"]
    kind = " step" if step else ""
    if z_dist_at is not None:
        parts.append(f"z dist.{kind} {z_dist_at:g} s" + (" up" if fz > 0 else ""))
    if roll_dist_at is not None:
        parts.append(f"roll dist.{kind} {roll_dist_at:g} s" + (" (-)" if tx < 0 else ""))
    if mass is not None:
        parts.append(f"m = {1000 * mass:.0f} g")
    sc = Scenario.tilt(angle_deg, disturbances=(dz, dr), params=p, t_final=t_final,
                       name=name or ", ".join(parts))
    if sample_and_hold:
        sc = replace(sc, sample_and_hold=True)
    return sc


NMPC_HORIZON = 10
"""Samples the beyond section's NMPC predicts (with :data:`NMPC_RATE`, a 0.4 s horizon, as
:class:`~quadctl.NMPC`'s default of 20 samples at 50 Hz)."""

NMPC_RATE = 25.0
"""The beyond section's NMPC's sample rate [Hz]: half :class:`~quadctl.NMPC`'s default, which
halves the QPs of a run (a 0.2 s horizon at 50 Hz does not recover from 15°)."""


def study_nmpc() -> NMPC:
    """The NMPC of the beyond sections (:mod:`quadctl.thesis.beyond` and the embedded cost): the RTI with
    its default weights, :data:`NMPC_HORIZON` samples at :data:`NMPC_RATE`.

    Returns
    -------
    NMPC

    Examples
    --------
    >>> study_nmpc()
    NMPC(horizon=10, rate=25 Hz, scheme='rti')
    """
    return NMPC(horizon=NMPC_HORIZON, rate=NMPC_RATE)
