"""The chapter-5 scenarios, with the disturbances the thesis leaves unspecified.

The thesis applies "external disturbances" on the altitude at 5 s and on the
roll angle at 7 s (section 5.3's 15-degree run) and on the altitude at 7 s
(section 5.2's 15-degree run) without giving their size, shape or
direction; its 55-degree runs state none (the captions of Figures 5.13-5.16,
section 5.2's: "Without Disturbances").  Which run, disturbed or not, each
table set follows is a reading scored by the reading study
(:data:`quadctl.thesis.readings.READING_SPACE`: ``run``, ``disturbances``);
the reproduction's readings (:data:`quadctl.thesis.readings.REPRODUCTION`)
follow undisturbed runs (the backstepping's 15-degree run, the sliding
mode's 55-degree one), so the pulse sizes below enter the figures of the
disturbed runs and the readings that keep the pulses, no table of the
reproduction.  What follows is quadctl's assumption: short rectangular
pulses of 0.2 s at those times, the same for every controller, sized from
what the thesis's tables say under the readings of the study's first pass
(:data:`quadctl.thesis.readings.PULSE_SIZING`;
:func:`quadctl.thesis.readings.estimate_disturbances` re-measures both):

* altitude: a downward force of 0.25 N (3.9 % of the nominal weight).
  Table 5.9 gives the backstepping altitude a settling time of 7.42 s with
  the pulse at 7 s; on motors whose supply is floored at 0 V and with
  ``A5 = 10 I``, eqs 4.34-4.40 settle before 7 s undisturbed and re-enter
  their band 0.42 s after the onset for a pulse of 0.247 N (the round 0.25 N
  gives 7.65 s).  That size is fitted to the very entry it reproduces,
  which is why the reading study ranks that reading below the undisturbed
  one with no supply limit and ``A5 = I`` (7.61 s, no pulse at all).
* roll: a body torque of 0.001 N m (a 0.0043 N push at the arm's end).
  Table 5.11 gives the sliding-mode roll a settling time of 2.69 s although
  the roll pulse comes at 7 s, so the pulse never took the roll out of its
  2 % band again.  How large a pulse that allows depends on the reading of
  the law: with Table 5.15's gains from 15 degrees, below 0.0070 N m for eqs
  4.42-4.50 in SI units (as printed) and below 0.0018 N m for the same law
  written in degrees (``error_units="deg"``, where ``k1`` acts in deg/s^2).
  0.001 N m is a round size inside the bound of every reading the study
  scores, so below it the pulse changes no entry of Tables 5.11-5.14 and
  cannot decide between the readings.

Every study scenario carries both disturbance slots (with zero magnitude
where a scenario has none), so all scenarios share one compiled closed loop
per controller.
"""

from __future__ import annotations

import math
from dataclasses import replace

from ..params import QuadrotorParams
from ..scenarios import Disturbance, Scenario

__all__ = ["Z_FORCE", "ROLL_TORQUE", "PULSE", "REALISTIC_OMEGA_MAX", "THESIS_PARAMS",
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
Z_FORCE = -0.25
"""Altitude disturbance [N] (downward; sized from Table 5.9 under the 0 V floor
and ``A5 = 10 I``, see the module docstring; no table of the reproduction
depends on it)."""
ROLL_TORQUE = 0.001
"""Roll disturbance [N m] (below the bound Table 5.11 implies under every
reading of the sliding-mode law, module docstring)."""
PULSE = 0.2
"""Disturbance duration [s]."""
REALISTIC_OMEGA_MAX = round((2.0 ** 0.5) * _P.hover_speed)
"""Rotor speed limit [rad/s] of the "realistic actuators" runs: a thrust-to-weight
ratio of 2, i.e. sqrt(2) times the hover speed (about 319 rad/s, 3050 rpm)."""


def study_scenario(angle_deg: float, *, z_dist_at=None, roll_dist_at=None, mass=None,
                   params=None, t_final: float = 15.0, name=None, z_force=None,
                   roll_torque=None, sample_and_hold: bool = False) -> Scenario:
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
        Pulse sizes [N], [N m] (default :data:`Z_FORCE`, :data:`ROLL_TORQUE`).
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
    dz = Disturbance("fz", fz if z_dist_at is not None else 0.0,
                     start=z_dist_at if z_dist_at is not None else 0.0, duration=PULSE)
    dr = Disturbance("tx", tx if roll_dist_at is not None else 0.0,
                     start=roll_dist_at if roll_dist_at is not None else 0.0, duration=PULSE)
    parts = [f"{angle_deg:g} deg"]
    if z_dist_at is not None:
        parts.append(f"z dist. {z_dist_at:g} s")
    if roll_dist_at is not None:
        parts.append(f"roll dist. {roll_dist_at:g} s")
    if mass is not None:
        parts.append(f"m = {1000 * mass:.0f} g")
    sc = Scenario.tilt(angle_deg, disturbances=(dz, dr), params=p, t_final=t_final,
                       name=name or ", ".join(parts))
    if sample_and_hold:
        sc = replace(sc, sample_and_hold=True)
    return sc
