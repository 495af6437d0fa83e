"""Classical loop analysis of the PID channels: margins, crossovers, bandwidth,
Bode plots, and what the linear analysis misses.

For each PID loop (roll, pitch, yaw, altitude) :func:`loop_report` forms

* the controller ``C(s) = Kp + Ki/s + Kd s`` (``Kd s N/(s + N)`` with the
  PID's ``derivative_filter`` ``N``),
* the plant ``G(s)``, the channel transfer function of the hover
  linearization (:func:`quadctl.linearization.channel_tf`),
* the loop ``L = C G`` and the complementary sensitivity
  ``T = feedback(L, 1)``,

and measures them with python-control: gain and phase margins and their
crossover frequencies (``control.stability_margins``, the same numbers as
``control.margin`` and MATLAB's ``margin``), the delay margin, the
stability margin (smallest distance of ``L(jw)`` to -1), the closed-loop
bandwidth (``control.bandwidth``), the closed-loop poles, and two sets of
step metrics of the linear closed loop, which answer different questions:

* **reference step** (``rise_time``, ``settling_time``, ``overshoot``): the
  unit step of ``T`` (``T_ref`` for the derivative on the measurement) from
  rest -- what ``stepinfo(T)`` gives in MATLAB;
* **recovery** (``recovery_rise_time``, ``recovery_settling_time``,
  ``recovery_overshoot``): the return to 0 from an initial offset -- a tilt
  or an altitude error at rest, controller states at zero, as in
  :meth:`Scenario.tilt <quadctl.scenarios.Scenario.tilt>` -- with zero
  reference.  For ``G = b / s^2`` the response is ``y0 (1 + G C_D) /
  (s (1 + L))``, ``C_D`` the PID's derivative part (its filter starts at
  its steady value, so it adds no kick); the system is linear, so these
  times do not depend on the size of the offset.

On these loops they differ by orders of magnitude: ``T``'s zeros (those of
``L``) nearly cancel its slow poles, so a reference step sees only the fast
pole (a roll rise of about 2 ms for the APSO gains), while a recovery excites
the slow poles too (about 0.9 s).  The nonlinear recovery is
:func:`nonlinear_comparison`'s.

Margins in dB are ``20 log10`` of the factor, the dB of the magnitude axis
of :meth:`LoopReport.bode` (which always plots the magnitude in dB).

Naming of the two crossover frequencies follows MATLAB's ``margin``:
``phase_crossover`` (MATLAB ``Wcg``) is where the phase is -180 deg and the
gain margin is measured; ``gain_crossover`` (MATLAB ``Wcp``) is where
``|L| = 1`` and the phase margin is measured.

Reading the numbers for these loops.  A PID on a double integrator has
three poles at the origin in ``L``: the phase starts at -270 deg and crosses
-180 deg at a *low* frequency, where ``|L| >> 1``.  The loop is therefore
conditionally stable: the gain margin returned by ``margin`` is smaller
than 1 (negative dB) and is a gain *reduction* margin -- the loop gain can
be divided by ``1/GM`` before it goes unstable -- while no gain increase
destabilizes it (``gain_margin_upper`` is infinite).  Both are reported.

What linear analysis misses is measured by :func:`nonlinear_comparison`:
the nonlinear closed loop of the chosen model (actuator clipping, the tilt
coupling of thrust, gyroscopic and Coriolis terms, the ``1/(cos phi cos
theta)`` gravity compensation, PID output limits) against the linearized
closed loop from the same initial condition.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import channels as _chan
from .controllers.pid import PID, PIDGains
from .model import QuadrotorModel
from .params import QuadrotorParams
from .tables import Table

__all__ = [
    "loop_report", "LoopReport", "LoopChannel", "LoopMargins", "loop_margins", "pid_tf",
    "nonlinear_comparison", "NonlinearComparison", "ComparisonRow", "LOOP_CHANNELS",
]

_DEG = 180.0 / math.pi
_REF_STATES: tuple[str, ...] = tuple(c.state for c in _chan.CHANNELS)
"""Reference rows of the laws' reference matrix, in order."""

LOOP_CHANNELS: dict[str, tuple[str, str]] = {
    c.name: (c.state, c.input) for c in _chan.channels(_chan.ATTITUDE_ALTITUDE)}
"""PID loop -> (controlled state, input), from :data:`quadctl.channels.CHANNELS`.
Any name of a channel (its state, an alias) selects its loop."""


# ----------------------------------------------------------------------------
# argument checking
# ----------------------------------------------------------------------------
def _loop_channel(name) -> str:
    try:
        ch = _chan.channel(name).name if isinstance(name, str) else None
    except ValueError:
        ch = None
    if ch not in LOOP_CHANNELS:
        raise ValueError(f"unknown loop channel {name!r}; expected one of {list(LOOP_CHANNELS)} "
                         f"(or their states {[s for s, _ in LOOP_CHANNELS.values()]})")
    return ch


def _channels(channels) -> tuple[str, ...]:
    try:
        chs = _chan.channels(channels, allowed=tuple(LOOP_CHANNELS))
    except (TypeError, ValueError) as e:
        raise ValueError(f"channels: {e}") from None
    if not chs:
        raise ValueError("channels must name at least one loop")
    return tuple(c.name for c in chs)


def _as_pid(pid) -> PID:
    if isinstance(pid, PID):
        return pid
    if isinstance(pid, PIDGains):
        return PID(pid)
    if isinstance(pid, str):
        return PID.preset(pid)
    raise TypeError(f"pid must be a quadctl PID, PIDGains or a preset name, got "
                    f"{type(pid).__name__}")


def _as_model(model) -> QuadrotorModel:
    if model is None:
        return QuadrotorModel()
    if not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
    if model.actuation != "wrench":
        raise ValueError(f"model must be wrench-level (inputs U1..U4) for the PID loop analysis, "
                         f"got actuation={model.actuation!r}")
    return model


def _as_params(params, model) -> QuadrotorParams:
    if params is None:
        return model.params
    if not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    return params


# ----------------------------------------------------------------------------
# margins
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of a SISO loop transfer function ``L`` (unit negative feedback).

    Attributes
    ----------
    gain_margin : float
        Gain margin as a factor (MATLAB ``Gm``, python-control ``gm``):
        ``1/|L(j w)|`` at the phase crossover that python-control and
        MATLAB report.  ``inf`` if the phase never crosses -180 deg.  A value
        below 1 is a gain-reduction margin (conditionally stable loop).
    gain_margin_db : float
        ``20 log10(gain_margin)`` [dB].
    phase_margin : float
        Phase margin [deg] (MATLAB ``Pm``), ``inf`` without gain crossover.
    phase_crossover : float
        Frequency where the gain margin is measured, phase = -180 deg
        [rad/s] (MATLAB ``Wcg``, python-control ``wpc``); NaN if none.
    gain_crossover : float
        Frequency where the phase margin is measured, ``|L| = 1`` [rad/s]
        (MATLAB ``Wcp``, python-control ``wgc``); NaN if none.
    delay_margin : float
        Smallest pure time delay that destabilizes the loop [s]:
        ``min_i PM_i [rad] / w_i`` over all gain crossovers ``w_i``
        (MATLAB ``allmargin``'s ``DelayMargin``); ``inf`` without gain
        crossover, 0 if the closed loop is already unstable.
    stability_margin : float
        ``min_w |1 + L(j w)|``, the distance of the Nyquist curve to -1
        (python-control's ``sm``; see the note below) [-].
    stability_margin_frequency : float
        Where that minimum is reached [rad/s] (``inf`` when it is the limit
        ``w -> inf``).
    gain_margin_lower : float
        Largest gain-margin factor below 1 over all phase crossovers: a
        closed-loop-stable loop goes unstable if its gain is multiplied by
        less than this (0 if no such crossover).
    gain_margin_upper : float
        Smallest gain-margin factor above 1 over all phase crossovers: a
        closed-loop-stable loop goes unstable if its gain is multiplied by
        more than this (``inf`` if no such crossover).
    closed_loop_stable : bool
        All poles of ``feedback(L, 1)`` in the open left half plane (inside
        the unit circle in discrete time).

    Notes
    -----
    python-control's ``sm`` only looks at stationary points of
    ``|1 + L(j w)|`` and returns ``inf`` when the infimum is the limit
    ``w -> 0`` or ``w -> inf``; for a strictly proper ``L``,
    ``|1 + L(j inf)| = 1``, so ``sm <= 1`` always.  :func:`loop_margins`
    adds both limits; where python-control's ``sm`` is finite and smaller,
    the two agree.
    """

    gain_margin: float
    gain_margin_db: float
    phase_margin: float
    phase_crossover: float
    gain_crossover: float
    delay_margin: float
    stability_margin: float
    stability_margin_frequency: float
    gain_margin_lower: float
    gain_margin_upper: float
    closed_loop_stable: bool

    def margin(self) -> tuple[float, float, float, float]:
        """MATLAB's ``[Gm, Pm, Wcg, Wcp] = margin(L)``.

        Returns
        -------
        tuple of float
            ``(gain_margin, phase_margin, phase_crossover, gain_crossover)``.

        Examples
        --------
        >>> import control
        >>> m = loop_margins(control.tf(1, [1, 2, 1, 0]))
        >>> [round(v, 4) for v in m.margin()]
        [2.0, 21.3864, 1.0, 0.6823]
        """
        return (self.gain_margin, self.phase_margin, self.phase_crossover, self.gain_crossover)


def _f(v) -> float:
    return float(np.real(v)) if v is not None else math.nan


def _is_stable(sys) -> bool:
    p = np.atleast_1d(np.asarray(sys.poles(), dtype=complex))
    if p.size == 0:
        return True
    if sys.isdtime(strict=True):
        return bool(np.all(np.abs(p) < 1.0 - 1e-12))
    return bool(np.all(p.real < 0.0))


def _freqresp(L, w):
    return np.asarray(L(1j * np.asarray(w) if not L.isdtime(strict=True)
                        else np.exp(1j * np.asarray(w) * L.dt))).ravel()


def loop_margins(L) -> LoopMargins:
    """Gain, phase, delay and stability margins of a SISO loop, via python-control.

    This is the code path of :func:`loop_report` (and of MATLAB's
    ``margin``/``allmargin`` semantics): ``control.stability_margins(L)``
    gives the reported margins and crossovers, ``returnall=True`` gives every
    crossover for the delay margin and the lower/upper gain margins.

    Parameters
    ----------
    L : control.TransferFunction or control.StateSpace
        SISO open-loop transfer function, continuous or discrete.

    Returns
    -------
    LoopMargins

    Raises
    ------
    ValueError
        ``L`` is not SISO.
    TypeError
        ``L`` is not a python-control LTI system.

    Examples
    --------
    The first example of MATLAB's ``margin`` reference page:

    >>> import control
    >>> m = loop_margins(control.tf(1, [1, 2, 1, 0]))
    >>> round(m.gain_margin_db, 2), round(m.phase_margin, 1)    # MATLAB: 6.02 dB, 21.4 deg
    (6.02, 21.4)
    >>> round(m.phase_crossover, 3), round(m.gain_crossover, 3)  # at 1 rad/s, 0.682 rad/s
    (1.0, 0.682)
    """
    import control

    if not isinstance(L, (control.TransferFunction, control.StateSpace)):
        raise TypeError(f"L must be a python-control TransferFunction or StateSpace, got "
                        f"{type(L).__name__}")
    if L.ninputs != 1 or L.noutputs != 1:
        raise ValueError(f"L must be SISO, got {L.noutputs} outputs x {L.ninputs} inputs")
    gm, pm, sm, wpc, wgc, wms = (_f(v) for v in control.stability_margins(L))
    gms, pms, _, _, wgcs, _ = (np.atleast_1d(np.asarray(v, dtype=float))
                               for v in control.stability_margins(L, returnall=True))
    stable = _is_stable(control.feedback(L, 1))
    # delay margin over every gain crossover
    if wgcs.size == 0:
        dm = math.inf
    elif not stable:
        dm = 0.0
    else:
        dms = [((p % 360.0) / _DEG) / w for p, w in zip(pms, wgcs) if w > 0]
        dm = min(dms) if dms else math.inf
    # stability margin including the limits w -> 0 and w -> inf
    cand = [(sm, wms)] if math.isfinite(sm) else []
    if L.isdtime(strict=True):
        wn = math.pi / L.dt
        for w in (0.0, wn):
            v = abs(1 + _freqresp(L, [w])[0])
            cand.append((float(v), w))
    else:
        Ltf = L if isinstance(L, control.TransferFunction) else control.tf(L)
        num, den = np.atleast_1d(Ltf.num[0][0]), np.atleast_1d(Ltf.den[0][0])
        num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
        den = np.trim_zeros(den, "f")
        # w -> inf: |1 + L(j inf)| = |1 + lim L|
        linf = num[0] / den[0] if num.size == den.size else (0.0 if num.size < den.size else math.inf)
        cand.append((abs(1 + linf), math.inf))
        # w -> 0
        k0 = 0
        while k0 < den.size and den[-1 - k0] == 0:
            k0 += 1
        if k0 == 0:
            cand.append((float(abs(1 + num[-1] / den[-1])), 0.0))
    sm_val, sm_w = min(cand, key=lambda c: c[0])
    lower = [g for g in gms if g < 1.0]
    upper = [g for g in gms if g > 1.0]
    return LoopMargins(
        gain_margin=gm,
        gain_margin_db=20.0 * math.log10(gm) if gm > 0 else -math.inf,
        phase_margin=pm, phase_crossover=wpc, gain_crossover=wgc, delay_margin=float(dm),
        stability_margin=float(sm_val), stability_margin_frequency=float(sm_w),
        gain_margin_lower=float(max(lower)) if lower else 0.0,
        gain_margin_upper=float(min(upper)) if upper else math.inf,
        closed_loop_stable=stable)


# ----------------------------------------------------------------------------
# the PID's transfer function
# ----------------------------------------------------------------------------
def pid_tf(pid, channel: str, params=None):
    """Transfer function ``C(s)`` of one loop of a PID, from the error to the loop's output.

    ``C(s) = Kp + Ki/s + Kd s`` (improper), or with the PID's
    ``derivative_filter`` ``N``, ``Kp + Ki/s + Kd s N/(s + N)``; times ``Kp`` of
    ``1 + Ki/s + ...`` for ``form="ideal"``, times ``180/pi`` on an angle loop
    with ``error_units="deg"``, and, for ``loop_output="acceleration"`` (the
    default), times the conversion of the commanded acceleration into the
    loop's input (``m``, ``Ixx / l``, ``Iyy / l``, ``Izz`` or ``Izz / l``), so
    that ``C`` always ends in ``U1..U4``.

    Parameters
    ----------
    pid : PID or PIDGains or str
        The controller (a gains set or preset name gives a default PID).
    channel : {"roll", "pitch", "yaw", "altitude"}
        Or the state names ``phi, theta, psi, z``.
    params : QuadrotorParams, optional
        What the controller believes (the conversion of an acceleration
        output); default Table 3.1.

    Returns
    -------
    control.TransferFunction
        Named ``C_<channel>``, input ``e_<state>``, output ``U1..U4``.

    Raises
    ------
    ValueError
        Unknown ``channel``.

    Examples
    --------
    >>> import quadctl as qc
    >>> C = pid_tf(qc.PID.preset("trial_and_error", loop_output="wrench"), "roll")
    >>> C.num[0][0].tolist(), C.den[0][0].tolist()      # (4.5 s^2 + 6 s + 1.1) / s
    ([4.5, 6.0, 1.1], [1.0, 0.0])
    >>> C = pid_tf(qc.PID.preset("trial_and_error"), "roll")   # an acceleration: times Ixx / l
    >>> [round(v, 6) for v in C.num[0][0].tolist()]
    [0.146739, 0.195652, 0.03587]
    >>> pid_tf(qc.PID(derivative_filter=100.0), "yaw").den[0][0].tolist()
    [1.0, 100.0, 0.0]
    """
    import control

    pid = _as_pid(pid)
    ch = _loop_channel(channel)
    kp, ki, kd = _loop_gains(pid, ch, params)
    state, inp = LOOP_CHANNELS[ch]
    N = pid.derivative_filter
    if N is None:
        num, den = [kd, kp, ki], [1.0, 0.0]
    else:
        # Kp s (s + N) + Ki (s + N) + Kd N s^2 over s (s + N)
        num = [kp + kd * N, kp * N + ki, ki * N]
        den = [1.0, N, 0.0]
    num = np.trim_zeros(np.asarray(num, float), "f")
    if num.size == 0:
        num = np.zeros(1)
    return control.tf(num, den, inputs=[f"e_{state}"], outputs=[inp], name=f"C_{ch}")


def _loop_gains(pid, ch, params=None):
    """``(Kp, Ki, Kd)`` of one loop from its error [rad or m] to its input ``U``: the
    ideal form's ``Kp`` multiplied in, the degree reading's ``180/pi`` and an
    acceleration output's conversion (``m``, ``Ixx/l``, ``Iyy/l``, ``Izz`` or ``Izz/l``
    of ``params``, default Table 3.1)."""
    g = pid.gains
    kp, ki, kd = (getattr(g, f"{ch}_{t}") for t in ("kp", "ki", "kd"))
    if pid.form == "ideal":
        ki, kd = kp * ki, kp * kd
    scale = pid.input_gain(ch, params)
    return scale * kp, scale * ki, scale * kd


def _pi_part(pid, ch, params=None):
    """The part of C that acts on the reference when the derivative is on the measurement."""
    import control

    kp, ki, _ = _loop_gains(pid, ch, params)
    return control.tf([kp, ki], [1.0, 0.0])


# ----------------------------------------------------------------------------
# step metrics of a stable LTI closed loop
# ----------------------------------------------------------------------------
def _step_metrics(sys, *, recovery: bool = False):
    """(rise time, settling time, overshoot, source) of the unit step of a stable SISO
    system, by :func:`quadctl.stepresponse.stepinfo` (exact on stiff loops, whose poles
    lie five decades apart).  ``recovery=True``: the step response of a recovery
    transfer function, which starts at 1 and returns to 0 (``yinit=1, yfinal=0``)."""
    from .stepresponse import stepinfo

    s = stepinfo(sys, yinit=1.0, yfinal=0.0) if recovery else stepinfo(sys)
    return (float(s.RiseTime), float(s.SettlingTime), float(s.Overshoot),
            "quadctl.stepresponse.stepinfo")


def _derivative_part(pid, ch, params=None):
    """The derivative part ``C_D`` of a loop's PID: ``Kd s``, or ``Kd N s / (s + N)``."""
    import control

    kd = _loop_gains(pid, ch, params)[2]
    N = pid.derivative_filter
    if N is None:
        return control.tf([kd, 0.0], [1.0])
    return control.tf([kd * N, 0.0], [1.0, N])


def _recovery_tf(pid, ch, G, L, params=None):
    """``(1 + G C_D) / (1 + L)``: its unit step is the recovery from a unit offset at rest
    with zero reference (plant ``b / s^2`` at rest, controller states at zero, the
    derivative filter at its steady value)."""
    import control

    num = 1 + G * _derivative_part(pid, ch, params)
    return control.minreal(num * control.feedback(1, L), tol=1e-9, verbose=False)


# ----------------------------------------------------------------------------
# the report
# ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LoopChannel:
    """Loop analysis of one PID channel at hover.

    Attributes
    ----------
    channel : str
        ``"roll"``, ``"pitch"``, ``"yaw"`` or ``"altitude"``.
    state : str
        The controlled state (``phi``, ``theta``, ``psi``, ``z``; rad or m).
    input : str
        The loop's output / plant input (``U2``, ``U3``, ``U4`` [N m or N],
        ``U1`` [N]).
    C : control.TransferFunction
        PID ``C(s)`` from the error [rad or m] to the input.
    G : control.TransferFunction
        Plant ``G(s)`` at hover from the input to the state.
    L : control.TransferFunction
        Loop ``L = C G`` [-].
    T : control.TransferFunction
        Complementary sensitivity ``feedback(L, 1)`` [-].
    T_ref : control.TransferFunction
        Reference-to-output closed loop of the PID's structure: ``T`` for
        the derivative on the error (eq 4.6), ``(Kp + Ki/s) G / (1 + L)``
        for the derivative on the measurement.
    gain_margin : float
        Gain margin factor (MATLAB ``Gm``) [-]; below 1: a gain-reduction margin.
    gain_margin_db : float
        Gain margin [dB].
    gain_margin_lower, gain_margin_upper : float
        Gain factors below/above 1 that destabilize the loop [-] (0 / inf if none).
    phase_margin : float
        Phase margin (MATLAB ``Pm``) [deg].
    phase_crossover : float
        Frequency of the gain margin, phase -180 deg (MATLAB ``Wcg``) [rad/s].
    gain_crossover : float
        Frequency of the phase margin, ``|L| = 1`` (MATLAB ``Wcp``) [rad/s].
    delay_margin : float
        Destabilizing pure delay, ``PM [rad] / gain_crossover`` [s].
    stability_margin : float
        ``min |1 + L(jw)|`` [-].
    stability_margin_frequency : float
        Where it is reached [rad/s].
    bandwidth : float
        ``control.bandwidth(T)``: first frequency where ``|T|`` is 3 dB below
        its DC value [rad/s].
    poles : numpy.ndarray
        Closed-loop poles (of ``T``) [rad/s].
    stable : bool
        All closed-loop poles in the open left half plane.
    rise_time, settling_time : float
        10-90 % rise and 2 % settling time of the unit *reference step* of
        the linear closed loop ``T_ref`` (``T`` for the derivative on the
        error), from rest [s] (NaN if unstable).  Not the recovery from a
        tilt: see `recovery_settling_time`.
    overshoot : float
        Its overshoot [%].
    step_metrics_source : str
        ``"quadctl.stepresponse.stepinfo"`` (empty if unstable).
    R : control.TransferFunction or None
        Recovery transfer function ``(1 + G C_D) / (1 + L)`` [-]: ``y0``
        times its unit step is the linear closed loop's return to 0 from an
        initial offset ``y0`` (tilt or altitude error) at rest, with zero
        reference and the controller states at zero (``C_D`` the PID's
        derivative part).
    recovery_rise_time, recovery_settling_time : float
        10-90 % rise and 2 % settling time of that recovery [s] (the same
        for any ``y0``: the system is linear; NaN if unstable).
    recovery_overshoot : float
        How far it crosses 0, in % of the offset.
    """

    channel: str
    state: str
    input: str
    C: object
    G: object
    L: object
    T: object
    T_ref: object
    gain_margin: float
    gain_margin_db: float
    gain_margin_lower: float
    gain_margin_upper: float
    phase_margin: float
    phase_crossover: float
    gain_crossover: float
    delay_margin: float
    stability_margin: float
    stability_margin_frequency: float
    bandwidth: float
    poles: np.ndarray
    stable: bool
    rise_time: float
    settling_time: float
    overshoot: float
    step_metrics_source: str
    R: object = None
    recovery_rise_time: float = math.nan
    recovery_settling_time: float = math.nan
    recovery_overshoot: float = math.nan

    @property
    def margins(self) -> LoopMargins:
        """The margins as a :class:`LoopMargins`."""
        names = [f.name for f in dataclasses.fields(LoopMargins) if f.name != "closed_loop_stable"]
        return LoopMargins(**{n: getattr(self, n) for n in names}, closed_loop_stable=self.stable)


# (column title, unit, attribute, number format) of the report table
_COLUMNS = (
    ("channel", "", "channel", None),
    ("GM", "dB", "gain_margin_db", ".4g"),
    ("GM upper", "-", "gain_margin_upper", ".4g"),
    ("PM", "deg", "phase_margin", ".4g"),
    ("w_GM", "rad/s", "phase_crossover", ".4g"),
    ("w_PM = wc", "rad/s", "gain_crossover", ".4g"),
    ("delay margin", "s", "delay_margin", ".4g"),
    ("stability margin", "-", "stability_margin", ".4g"),
    ("bandwidth", "rad/s", "bandwidth", ".4g"),
    ("ref. step rise", "s", "rise_time", ".4g"),
    ("ref. step settling", "s", "settling_time", ".4g"),
    ("ref. step overshoot", "%", "overshoot", ".3g"),
    ("recovery rise", "s", "recovery_rise_time", ".4g"),
    ("recovery settling", "s", "recovery_settling_time", ".4g"),
    ("recovery overshoot", "%", "recovery_overshoot", ".3g"),
    ("stable", "", "stable", None),
)
_CSV_FIELDS = ("channel", "state", "input", "gain_margin", "gain_margin_db", "gain_margin_lower",
               "gain_margin_upper", "phase_margin", "phase_crossover", "gain_crossover",
               "delay_margin", "stability_margin", "stability_margin_frequency", "bandwidth",
               "stable", "rise_time", "settling_time", "overshoot", "step_metrics_source",
               "recovery_rise_time", "recovery_settling_time", "recovery_overshoot")

#: What the table's columns mean, as its notes.
_TABLE_NOTES = (
    "GM, PM: gain and phase margins as control.margin and MATLAB's margin report them; GM in "
    "dB is 20 log10 of the factor, the dB of the Bode magnitude axis (bode()).",
    "ref. step: the unit reference step of the linear closed loop T = L / (1 + L) from rest "
    "(MATLAB's stepinfo(T)).",
    "recovery: the linear closed loop's return to 0 from an initial offset at rest (a tilt, "
    "an altitude error), zero reference -- the scenario of Scenario.tilt; the same for any "
    "offset size.  The nonlinear recovery: nonlinear_comparison().",
)


def _cell(v):
    """A report value as a Table cell (verdicts as words, numbers as floats)."""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "NO"
    if isinstance(v, (float, np.floating)):
        return float(v)
    return v


def _full_precision(x: float) -> str:
    return repr(float(x))


def _record_table(names, records, title="") -> Table:
    """Every named field of every record at full precision: the CSV form of a report."""
    return Table(names, [[getattr(r, n) for n in names] for r in records], title=title,
                 fmt=_full_precision, na_rep="nan")


def _write_markdown(path, table: Table) -> None:
    """A Markdown file: the table's title as the heading, then the table."""
    body = dataclasses.replace(table, title="").to_markdown()
    Path(path).write_text(f"# {table.title}\n\n{body}\n" if table.title else body + "\n")


class _Tabulated:
    """Markdown and notebook HTML of a result whose ``table()`` is a :class:`Table`."""

    def table(self) -> Table:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def to_markdown(self) -> str:
        """The result as Markdown (``self.table().to_markdown()``).

        Returns
        -------
        str
        """
        return self.table().to_markdown()

    def _repr_html_(self):
        return self.table().to_html()

    def _save(self, out_dir, stem: str, figures) -> dict:
        """Write ``<stem>.md`` and ``<stem>.csv`` and each ``(name, file, make_figure)`` figure
        to `out_dir` (created if missing); name -> path of every file written."""
        import matplotlib.pyplot as plt

        out = Path(os.fspath(out_dir))
        out.mkdir(parents=True, exist_ok=True)
        files = {"md": out / f"{stem}.md", "csv": out / f"{stem}.csv"}
        _write_markdown(files["md"], self.table())
        self.to_csv(files["csv"])
        for name, file, make in figures:
            fig = make()
            files[name] = out / file
            fig.savefig(files[name], dpi=110)
            plt.close(fig)
        return files


def _omega_limits(c) -> tuple[float, float]:
    """A frequency range showing every pole, zero and crossover of the loop."""
    f = [c.phase_crossover, c.gain_crossover, c.stability_margin_frequency, c.bandwidth]
    f += list(np.abs(np.atleast_1d(c.L.poles()))) + list(np.abs(np.atleast_1d(c.L.zeros())))
    f = [float(v) for v in f if np.isfinite(v) and v > 0]
    if not f:
        return (1e-2, 1e2)
    return (10 ** math.floor(math.log10(min(f)) - 0.5), 10 ** math.ceil(math.log10(max(f)) + 0.5))


@dataclass(frozen=True, eq=False)
class LoopReport(_Tabulated):
    """Loop analysis of a PID's channels at hover (see :func:`loop_report`).

    Attributes
    ----------
    channels : tuple of LoopChannel
        One per analysed loop, in the requested order.
    pid : PID
        The analysed controller.
    model : QuadrotorModel
        The model linearized for ``G`` and simulated by
        :meth:`nonlinear_comparison`.
    params : QuadrotorParams
        Plant parameters of the linearization.
    scenario : Scenario or None
        Default scenario of :meth:`nonlinear_comparison`.
    notes : tuple of str
        What the linear analysis ignores for this PID (output limits...).
    """

    channels: tuple
    pid: object
    model: object
    params: object
    scenario: object = None
    notes: tuple = ()

    def __getitem__(self, channel: str) -> LoopChannel:
        """The :class:`LoopChannel` of a loop (``"roll"`` or ``"phi"``...)."""
        ch = _loop_channel(channel)
        for c in self.channels:
            if c.channel == ch:
                return c
        raise KeyError(f"channel {channel!r} not in this report "
                       f"({[c.channel for c in self.channels]})")

    def __iter__(self):
        return iter(self.channels)

    def __len__(self):
        return len(self.channels)

    # -- tables -----------------------------------------------------------------
    def table(self) -> Table:
        """The margins as a :class:`~quadctl.tables.Table` (one row per channel).

        Returns
        -------
        Table
            Columns channel, GM [dB], GM upper, PM [deg], the two crossovers,
            delay, stability margin, bandwidth, the reference step's rise,
            settling and overshoot, the recovery's rise, settling and
            overshoot, stable; notes saying what the columns measure, then
            the report's notes.  ``print`` it for Markdown, or call
            ``to_csv``/``to_latex``/``to_html``/``to_pandas``.

        Examples
        --------
        >>> import quadctl as qc
        >>> rep = loop_report(qc.PID.preset("apso"), channels=("roll",))
        >>> print(rep.table().to_markdown().splitlines()[2])
        | channel | GM [dB] | GM upper [-] | PM [deg] | w_GM [rad/s] | w_PM = wc [rad/s] | delay margin [s] | stability margin [-] | bandwidth [rad/s] | ref. step rise [s] | ref. step settling [s] | ref. step overshoot [%] | recovery rise [s] | recovery settling [s] | recovery overshoot [%] | stable |
        """
        return Table([h for h, _, _, _ in _COLUMNS],
                     [[_cell(getattr(c, a)) for _, _, a, _ in _COLUMNS] for c in self.channels],
                     title=f"Loop analysis of {self.pid!r}", notes=_TABLE_NOTES + tuple(self.notes),
                     units=[u for _, u, _, _ in _COLUMNS], fmt=[f for _, _, _, f in _COLUMNS],
                     na_rep="-")

    def to_csv(self, path=None) -> str:
        """Write the report's numbers as CSV (full precision, GM as factor and dB).

        Parameters
        ----------
        path : str or os.PathLike, optional
            File to write.  ``None``: only return the text.

        Returns
        -------
        str
            The CSV text.

        Examples
        --------
        >>> import quadctl as qc
        >>> rep = loop_report(qc.PID.preset("apso"), channels=("yaw",))
        >>> rep.to_csv().splitlines()[0].split(",")[:4]
        ['channel', 'state', 'input', 'gain_margin']
        """
        return _record_table(_CSV_FIELDS, self.channels).to_csv(path)

    def __repr__(self):
        return f"<LoopReport {repr(self.pid)}: {', '.join(c.channel for c in self.channels)}>"

    # -- plots --------------------------------------------------------------------
    def bode(self, channel=None):
        """Bode plot of the loop ``L`` with its margins marked.

        Drawn with python-control's ``bode_plot`` (``display_margins=True``),
        plus annotations of GM at the phase crossover and PM at the gain
        crossover.  The magnitude is always in dB (``20 log10 |L|``,
        whatever ``control.config.defaults["freqplot.dB"]`` says), the unit
        of the gain margin in the annotation and in :meth:`table`; the
        phase is in degrees, as the phase margin.

        Parameters
        ----------
        channel : str, optional
            One loop; ``None``: every channel of the report, one column each.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import quadctl as qc
        >>> fig = loop_report(qc.PID.preset("apso"), channels=("roll",)).bode("roll")
        >>> len(fig.axes)
        2
        """
        import control
        import matplotlib.pyplot as plt

        chans = self.channels if channel is None else (self[channel],)
        n = len(chans)
        fig, axes = plt.subplots(2, n, figsize=(4.6 * n, 6.0), squeeze=False, sharex="col")
        for j, c in enumerate(chans):
            ax = np.array([[axes[0, j]], [axes[1, j]]])
            control.bode_plot(c.L, ax=ax, display_margins=True, title="", label=f"L_{c.channel}",
                              omega_limits=_omega_limits(c), dB=True,
                              magnitude_label="|L| [dB]", phase_label="phase of L [deg]")
            axm, axp = axes[0, j], axes[1, j]
            if math.isfinite(c.phase_crossover) and c.phase_crossover > 0:
                ygm = -c.gain_margin_db
                axm.annotate(f"GM = {c.gain_margin_db:.3g} dB\nat {c.phase_crossover:.3g} rad/s",
                             xy=(c.phase_crossover, ygm), xytext=(8, -28),
                             textcoords="offset points", fontsize=8,
                             arrowprops=dict(arrowstyle="->", lw=0.8))
            if math.isfinite(c.gain_crossover) and c.gain_crossover > 0:
                axp.annotate(f"PM = {c.phase_margin:.3g} deg\nat {c.gain_crossover:.3g} rad/s",
                             xy=(c.gain_crossover, -180.0 + c.phase_margin), xytext=(-90, -32),
                             textcoords="offset points", fontsize=8,
                             arrowprops=dict(arrowstyle="->", lw=0.8))
            axm.set_title(f"{c.channel}: L = C G ({c.input} -> {c.state})", fontsize=10)
        fig.tight_layout()
        return fig

    # -- output ------------------------------------------------------------------------
    def save(self, out_dir) -> dict:
        """Write ``loop_report.md``, ``loop_report.csv`` and ``bode_<channel>.png``.

        Parameters
        ----------
        out_dir : str or os.PathLike
            Folder (created if missing).

        Returns
        -------
        dict
            Name -> :class:`pathlib.Path` of every file written.

        Examples
        --------
        >>> import tempfile
        >>> import quadctl as qc
        >>> d = tempfile.mkdtemp()
        >>> sorted(loop_report(qc.PID(), channels=("z",)).save(d))
        ['bode_altitude', 'csv', 'md']
        """
        return self._save(out_dir, "loop_report", [
            (f"bode_{c.channel}", f"bode_{c.channel}.png", lambda ch=c.channel: self.bode(ch))
            for c in self.channels])

    # -- what the linear analysis misses ------------------------------------------------
    def nonlinear_comparison(self, scenario=None, *, model=None) -> "NonlinearComparison":
        """Nonlinear closed loop against its linearization from the same initial state.

        Parameters
        ----------
        scenario : Scenario, optional
            Default: the report's scenario, else ``Scenario.tilt(15)``.
        model : QuadrotorModel, optional
            Default: the report's model.

        Returns
        -------
        NonlinearComparison

        Examples
        --------
        >>> import quadctl as qc
        >>> rep = loop_report(qc.PID.preset("apso"), channels=("roll",))
        >>> cmp = rep.nonlinear_comparison(qc.Scenario.tilt(15, t_final=2.0))
        >>> cmp.rows[0].channel, cmp.rows[0].unit
        ('roll', 'deg')
        """
        return nonlinear_comparison(self.pid, model=model or self.model,
                                    scenario=scenario or self.scenario,
                                    channels=tuple(c.channel for c in self.channels),
                                    params=self.params)


def loop_report(pid, model=None, channels=_chan.ATTITUDE_ALTITUDE, *, params=None,
                out_dir=None, scenario=None) -> LoopReport:
    """Margins, crossovers, bandwidth and step metrics of a PID's loops at hover.

    Parameters
    ----------
    pid : PID or PIDGains or str
        The controller (a gains set or a Table 5.5 preset name gives a
        default :class:`~quadctl.controllers.pid.PID`).
    model : QuadrotorModel, optional
        Wrench-level model to linearize (default ``QuadrotorModel()``).
    channels : sequence of str
        Loops to analyse: ``"roll"``, ``"pitch"``, ``"yaw"``, ``"altitude"``
        (or ``phi, theta, psi, z``).
    params : QuadrotorParams, optional
        Plant parameters of the linearization (default: the model's).
    out_dir : str or os.PathLike, optional
        If given, :meth:`LoopReport.save` writes the tables and Bode plots
        there.
    scenario : Scenario, optional
        Default scenario of :meth:`LoopReport.nonlinear_comparison`.

    Returns
    -------
    LoopReport

    Raises
    ------
    ValueError
        Unknown or repeated channel, non-wrench model.
    TypeError
        Wrong argument types.

    Notes
    -----
    The gravity compensation of the PID vanishes from the linearization at
    hover; ``output_limits`` are ignored (listed in ``notes``).  The step
    metrics are computed by :func:`quadctl.stepresponse.stepinfo` on exact
    step responses: of ``T_ref`` for the reference step, of the recovery
    transfer function ``R`` for the recovery from an initial offset (see
    :class:`LoopChannel`).

    Examples
    --------
    >>> import quadctl as qc
    >>> rep = loop_report(qc.PID.preset("apso"))                # acceleration output: L = C / s^2
    >>> r = rep["roll"]
    >>> round(r.phase_margin, 1), round(r.gain_crossover)          # PM [deg], wc [rad/s]
    (86.0, 35)
    >>> r.gain_margin < 1, r.gain_margin_upper, r.stable             # conditionally stable
    (True, inf, True)
    >>> round(r.rise_time, 4), round(r.recovery_rise_time, 3)       # ref. step vs recovery [s]
    (0.0538, 0.826)
    >>> w = loop_report(qc.PID.preset("apso", loop_output="wrench"))["roll"]   # eqs 4.7-4.10
    >>> round(w.phase_margin, 1), round(w.gain_crossover)          # Table 5.5's gains in N/rad
    (89.9, 1059)
    """
    import control

    from .linearization import channel_tf

    pid = _as_pid(pid)
    model = _as_model(model)
    params = _as_params(params, model)
    chans = _channels(channels)
    if scenario is not None:
        from .scenarios import Scenario

        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    out = []
    for ch in chans:
        state, inp = LOOP_CHANNELS[ch]
        C = pid_tf(pid, ch, params=params)
        G = channel_tf(model, ch, params=params)
        L = control.tf(C * G, inputs=[f"e_{state}"], outputs=[state], name=f"L_{ch}")
        T = control.tf(control.feedback(L, 1), inputs=[f"ref_{state}"], outputs=[state],
                       name=f"T_{ch}")
        if pid.derivative == "measurement":
            Tr = control.minreal(_pi_part(pid, ch, params) * G * control.feedback(1, L), tol=1e-9,
                                 verbose=False)
            T_ref = control.tf(Tr, inputs=[f"ref_{state}"], outputs=[state], name=f"Tref_{ch}")
        else:
            T_ref = T
        m = loop_margins(L)
        poles = np.asarray(T.poles())
        stable = _is_stable(T)
        try:
            bw = float(control.bandwidth(T))
        except Exception:  # bandwidth undefined (zero or infinite DC gain)
            bw = math.nan
        R = control.tf(_recovery_tf(pid, ch, G, L, params), inputs=[f"{state}_0"], outputs=[state],
                       name=f"R_{ch}")
        if stable:
            rise, settle, over, src = _step_metrics(T_ref)
            r_rise, r_settle, r_over, _ = _step_metrics(R, recovery=True)
        else:
            rise = settle = over = r_rise = r_settle = r_over = math.nan
            src = ""
        out.append(LoopChannel(
            channel=ch, state=state, input=inp, C=C, G=G, L=L, T=T, T_ref=T_ref,
            gain_margin=m.gain_margin, gain_margin_db=m.gain_margin_db,
            gain_margin_lower=m.gain_margin_lower, gain_margin_upper=m.gain_margin_upper,
            phase_margin=m.phase_margin, phase_crossover=m.phase_crossover,
            gain_crossover=m.gain_crossover, delay_margin=m.delay_margin,
            stability_margin=m.stability_margin,
            stability_margin_frequency=m.stability_margin_frequency,
            bandwidth=bw, poles=poles, stable=stable, rise_time=rise, settling_time=settle,
            overshoot=over, step_metrics_source=src, R=R, recovery_rise_time=r_rise,
            recovery_settling_time=r_settle, recovery_overshoot=r_over))
    notes = []
    if pid.output_limits:
        notes.append(f"output_limits {pid.output_limits} are ignored by the linear analysis")
    if pid.derivative == "measurement":
        notes.append("derivative on the measurement: the step metrics are of T_ref = "
                     "(Kp + Ki/s) G / (1 + L), not of T")
    rep = LoopReport(channels=tuple(out), pid=pid, model=model, params=params, scenario=scenario,
                     notes=tuple(notes))
    if out_dir is not None:
        rep.save(out_dir)
    return rep


# ----------------------------------------------------------------------------
# what linear analysis misses: nonlinear vs linearized closed loop
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class ComparisonRow:
    """Nonlinear against linear prediction for one channel.

    Attributes
    ----------
    channel : str
    unit : str
        ``"deg"`` for the angles, ``"m"`` for altitude; every value below
        is in it.
    peak_deviation : float
        ``max |y_nonlinear - y_linear|``.
    peak_deviation_time : float
        When it happens [s].
    rms_deviation : float
        Root-mean-square of ``y_nonlinear - y_linear`` over the run.
    final_nonlinear, final_linear : float
        Values at the end of the run.
    settling_nonlinear, settling_linear : float
        2 % settling times (relative to the change from the initial value to
        the reference) [s]; NaN if not settled in the run.
    overshoot_nonlinear, overshoot_linear : float
        Overshoot [%] of the same normalized responses.
    """

    channel: str
    unit: str
    peak_deviation: float
    peak_deviation_time: float
    rms_deviation: float
    final_nonlinear: float
    final_linear: float
    settling_nonlinear: float
    settling_linear: float
    overshoot_nonlinear: float
    overshoot_linear: float


# (column title, unit, attribute, number format) of the comparison table; "unit" is
# the row's channel unit (deg or m)
_ROW_COLUMNS = (
    ("channel", "", "channel", None), ("unit", "", "unit", None),
    ("peak |nl - lin|", "", "peak_deviation", ".3g"), ("at", "s", "peak_deviation_time", ".3g"),
    ("rms |nl - lin|", "", "rms_deviation", ".3g"),
    ("final nl", "", "final_nonlinear", ".4g"), ("final lin", "", "final_linear", ".4g"),
    ("settling nl", "s", "settling_nonlinear", ".3g"),
    ("settling lin", "s", "settling_linear", ".3g"),
    ("overshoot nl", "%", "overshoot_nonlinear", ".3g"),
    ("overshoot lin", "%", "overshoot_linear", ".3g"),
)


@dataclass(frozen=True, eq=False)
class NonlinearComparison(_Tabulated):
    """The nonlinear closed loop and its linearization, run side by side.

    Attributes
    ----------
    t : numpy.ndarray
        Time [s].
    channels : tuple of str
    nonlinear : SimulationResult
        The nonlinear run (:func:`quadctl.simulate`).
    linear : dict
        Channel -> linear prediction (in the channel's SI unit, rad or m) on ``t``.
    rows : tuple of ComparisonRow
        The differences, per channel.
    linear_system : control.StateSpace
        The linearized closed loop (plant and controller states, deviation
        variables, reference inputs ``ref_<channel>[_d<order>]``).
    equilibrium : numpy.ndarray
        Plant and controller states of the equilibrium it is linearized at.
    saturation_fraction : float
        Fraction of samples in which a rotor of the nonlinear run was clipped.
    """

    t: np.ndarray
    channels: tuple
    nonlinear: object
    linear: dict
    rows: tuple
    linear_system: object
    equilibrium: np.ndarray
    saturation_fraction: float

    def table(self) -> Table:
        """The differences as a :class:`~quadctl.tables.Table` (one row per channel).

        Returns
        -------
        Table
            Peak and RMS deviation, final values, settling and overshoot of
            both runs, in each channel's display unit (the ``unit`` column);
            the rotor clipping of the nonlinear run as a note.

        Examples
        --------
        >>> import quadctl as qc
        >>> c = nonlinear_comparison(qc.PID(), scenario=qc.Scenario.tilt(15, t_final=1.0),
        ...                          channels=("yaw",))
        >>> c.table().cells[0][:2]
        ('yaw', 'deg')
        """
        return Table([h for h, _, _, _ in _ROW_COLUMNS],
                     [[_cell(getattr(r, a)) for _, _, a, _ in _ROW_COLUMNS] for r in self.rows],
                     title="Nonlinear closed loop vs its hover linearization",
                     notes=[f"Rotor clipping in the nonlinear run: "
                            f"{100 * self.saturation_fraction:.2f} % of samples."],
                     units=[u for _, u, _, _ in _ROW_COLUMNS],
                     fmt=[f for _, _, _, f in _ROW_COLUMNS], na_rep="-")

    def to_csv(self, path=None) -> str:
        """The rows as CSV (every field of :class:`ComparisonRow`, full precision);
        written to ``path`` if given.

        Parameters
        ----------
        path : str or os.PathLike, optional

        Returns
        -------
        str

        Examples
        --------
        >>> import quadctl as qc
        >>> c = nonlinear_comparison(qc.PID(), scenario=qc.Scenario.tilt(15, t_final=1.0),
        ...                          channels=("yaw",))
        >>> c.to_csv().splitlines()[0].split(",")[:3]
        ['channel', 'unit', 'peak_deviation']
        """
        names = [f.name for f in dataclasses.fields(ComparisonRow)]
        return _record_table(names, self.rows).to_csv(path)

    def plot(self):
        """Nonlinear and linear responses (top) and their difference (bottom) per channel.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import quadctl as qc
        >>> c = nonlinear_comparison(qc.PID(), scenario=qc.Scenario.tilt(15, t_final=1.0),
        ...                          channels=("roll", "z"))
        >>> len(c.plot().axes)
        4
        """
        import matplotlib.pyplot as plt

        n = len(self.channels)
        fig, axes = plt.subplots(2, n, figsize=(4.2 * n, 5.6), squeeze=False, sharex=True,
                                 gridspec_kw={"height_ratios": [2, 1]})
        for j, (ch, row) in enumerate(zip(self.channels, self.rows)):
            c = _chan.channel(ch)
            scale = c.scale
            y_nl = self.nonlinear[c.state] * scale
            y_l = self.linear[ch] * scale
            ax, axd = axes[0, j], axes[1, j]
            ax.plot(self.t, y_nl, label="nonlinear", lw=1.6)
            ax.plot(self.t, y_l, "--", label="linear (hover)", lw=1.4)
            ax.set_title(f"{ch} [{row.unit}]", fontsize=10)
            ax.grid(True, alpha=0.3)
            axd.plot(self.t, y_nl - y_l, color="C3", lw=1.2)
            axd.axhline(0.0, color="k", lw=0.5)
            axd.set_xlabel("t [s]")
            axd.set_ylabel(f"nl - lin [{row.unit}]")
            axd.grid(True, alpha=0.3)
            axd.annotate(f"peak {row.peak_deviation:.3g} {row.unit} at {row.peak_deviation_time:.3g} s",
                         xy=(0.98, 0.9), xycoords="axes fraction", ha="right", va="top", fontsize=8)
        axes[0, 0].legend(fontsize=8)
        fig.tight_layout()
        return fig

    def save(self, out_dir) -> dict:
        """Write ``nonlinear_comparison.{md,csv,png}`` to ``out_dir``.

        Parameters
        ----------
        out_dir : str or os.PathLike

        Returns
        -------
        dict
            Name -> :class:`pathlib.Path`.

        Examples
        --------
        >>> import tempfile
        >>> import quadctl as qc
        >>> c = nonlinear_comparison(qc.PID(), scenario=qc.Scenario.tilt(15, t_final=1.0),
        ...                          channels=("yaw",))
        >>> sorted(c.save(tempfile.mkdtemp()))
        ['csv', 'md', 'png']
        """
        return self._save(out_dir, "nonlinear_comparison",
                          [("png", "nonlinear_comparison.png", self.plot)])


def _settle_overshoot(y, t, y0, yf):
    try:
        from .stepresponse import stepinfo
    except ImportError:  # pragma: no cover - stepresponse is part of quadctl
        return math.nan, math.nan
    if abs(yf - y0) < 1e-12:
        return math.nan, math.nan
    s = stepinfo(y, t, yinit=y0, yfinal=yf)
    return float(s.SettlingTime), float(s.Overshoot)


def nonlinear_comparison(pid, model=None, scenario=None,
                         channels=_chan.ATTITUDE_ALTITUDE, *,
                         params=None) -> NonlinearComparison:
    """Simulate the nonlinear closed loop and its hover linearization from the same state.

    The nonlinear run is :func:`quadctl.simulate` (model, PID, scenario).
    The linear prediction is the Jacobian linearization of the *whole*
    closed loop -- plant ``f`` and the PID's symbolic law, integrators and
    derivative filters included -- about the hover equilibrium at the
    scenario's final references, simulated with ``control.forced_response``
    from the same initial plant and controller states, driven by the same
    references.  At hover the loops decouple, so each channel's prediction
    is that of its ``T``; everything the linear model leaves out (actuator
    clipping, thrust tilt, the ``1/(cos phi cos theta)`` compensation,
    gyroscopic terms, output limits) shows up as the difference.

    Parameters
    ----------
    pid : PID or PIDGains or str
    model : QuadrotorModel, optional
        Default ``QuadrotorModel()`` (rotors clipped to the feasible speeds).
    scenario : Scenario, optional
        Default ``Scenario.tilt(15)``.
    channels : sequence of str
        Channels to compare.
    params : QuadrotorParams, optional
        Plant parameters (default: the scenario's, else the model's).

    Returns
    -------
    NonlinearComparison

    Raises
    ------
    ValueError
        Unknown channel, or no hover equilibrium at the final references.

    Examples
    --------
    >>> import quadctl as qc
    >>> sc = qc.Scenario.tilt(15, t_final=2.0)
    >>> ideal = qc.QuadrotorModel(qc.QuadrotorParams(omega_max=float("inf")))
    >>> c = nonlinear_comparison("apso", model=ideal, scenario=sc, channels=("roll",))
    >>> c.rows[0].peak_deviation < 0.2        # deg: unlimited rotors, the linear model is close
    True
    >>> c = nonlinear_comparison("apso", scenario=sc, channels=("roll",))
    >>> c.saturation_fraction > 0.1, c.rows[0].peak_deviation > 2.0   # thrust-to-weight 2
    (True, True)
    """
    import control

    from .scenarios import Scenario
    from .simulation import closed_loop, simulate

    pid = _as_pid(pid)
    model = _as_model(model)
    chans = _channels(channels)
    if scenario is None:
        scenario = Scenario.tilt(15.0)
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if params is None:
        params = scenario.params or model.params
    elif not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    # the closed loop's linearization about hover at the final references
    cl = closed_loop(model, pid, scenario)
    r_eq = cl.reference_inputs(scenario.t_final)[0]
    r_eq[len(_REF_STATES):] = 0.0
    z_eq = cl.equilibrium(r_eq, params=params)
    sys = cl.linearize(r_eq, z_eq, params=params)
    res = simulate(model, pid, scenario, params=params)
    t = res.t
    x0 = np.asarray(scenario.initial_state(), float)[:model.nx]
    R0 = cl.reference_inputs(0.0)[0].reshape(-1, len(_REF_STATES))
    ref0 = {c: tuple(R0[:, i]) for i, c in enumerate(_REF_STATES)}
    z0 = np.r_[x0, pid.initial_state(x0, ref0)]
    U = (cl.reference_inputs(t) - r_eq).T
    lin = control.forced_response(sys, T=t, U=U, X0=z0 - z_eq)
    Y = np.asarray(lin.states) + z_eq[:, None]
    linear, rows = {}, []
    for ch in chans:
        state = LOOP_CHANNELS[ch][0]
        i = model.state_names.index(state)
        y_l = Y[i]
        linear[ch] = y_l
        y_nl = res[state]
        n = min(len(y_nl), len(y_l))
        scale, unit = _chan.channel(ch).scale, _chan.channel(ch).display_unit
        d = (y_nl[:n] - y_l[:n]) * scale
        k = int(np.argmax(np.abs(d)))
        yf = float(res.reference(state)[-1])
        s_nl, o_nl = _settle_overshoot(y_nl[:n], t[:n], float(y_nl[0]), yf)
        s_l, o_l = _settle_overshoot(y_l[:n], t[:n], float(y_l[0]), yf)
        rows.append(ComparisonRow(
            channel=ch, unit=unit, peak_deviation=float(abs(d[k])),
            peak_deviation_time=float(t[k]), rms_deviation=float(np.sqrt(np.mean(d**2))),
            final_nonlinear=float(y_nl[n - 1] * scale), final_linear=float(y_l[n - 1] * scale),
            settling_nonlinear=s_nl, settling_linear=s_l,
            overshoot_nonlinear=o_nl, overshoot_linear=o_l))
    return NonlinearComparison(t=t, channels=chans, nonlinear=res, linear=linear, rows=tuple(rows),
                               linear_system=sys, equilibrium=z_eq,
                               saturation_fraction=float(res.saturation_fraction))
