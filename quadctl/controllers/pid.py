"""The four PID loops of eqs 4.7-4.10 as a symbolic controller.

Sign convention.  The thesis writes every loop as ``U = Kp (y - y_r) + ...``.
For the altitude loop in chapter 3's NED frame (z down, ``z'' = g - U1/m``)
that is negative feedback; for the angle loops (``phi'' = b1 U2``) and for
altitude in the z-up frame of eq 4.11 it is positive feedback and unstable
for positive gains.  quadctl uses the negative-feedback form for all four
loops, ``e = y_r - y``, ``U = Kp e + Ki int(e) + Kd e'``, which is what the
thesis's positive gains of Table 5.5 must have meant.

Gravity.  Eq 4.7 has no hover term, and Table 5.5's PSO/APSO integral gains
(0.14 and 1.6) would need tens of seconds to build up the hover thrust, so
the thesis must have compensated gravity somehow.  ``gravity`` chooses:
``"none"`` (eq 4.7 literally), ``"constant"`` (``U1 = m g + PID``) or
``"tilt"`` (``U1 = (m g + PID) / (cos(phi) cos(theta))``, the compensation the
thesis's own SMC and backstepping laws use).

Readings.  Eqs 4.6-4.10 leave open how the loops were implemented; each open
choice is a named option (a discrete reading, never a fitted constant):

* ``loop_output``: ``"wrench"`` (eqs 4.7-4.10 as printed: the PID output *is*
  ``U1..U4``) or ``"acceleration"`` (the PID output is a commanded
  acceleration that the law turns into ``U`` through the mass and the
  inertias, the form in which the thesis writes its sliding-mode and
  backstepping laws): ``U2 = (Ixx / l) v``, ``U3 = (Iyy / l) v``,
  ``U4 = v / b3``, ``U1 = m v`` (then the gravity compensation below);
* ``b3`` (acceleration output only): the yaw input gain inverted,
  ``"1/Izz"`` (eq 3.35, the model's) or ``"l/Izz"`` (eq 3.45 as printed);
* ``gravity``: ``"none"``, ``"constant"``, ``"tilt"`` (above);
* ``derivative``: on the error (eq 4.6) or on the measurement, with
  ``derivative_filter`` the bandwidth ``N`` of a first-order filter or
  ``None`` (unfiltered);
* ``form``: ``"parallel"`` (eq 4.6, ``Kp e + Ki int(e) + Kd e'``) or
  ``"ideal"`` (``Kp (e + Ki int(e) + Kd e')``, the ideal/ISA form);
* ``error_units``: the angle errors in ``"rad"`` or in ``"deg"`` (the gains
  then multiply degrees; altitude is in metres either way);
* ``filter_start`` (with ``derivative_filter`` only): where the derivative
  filter starts.  ``"steady"``: at the unfiltered derivative of the initial
  state (no start-up transient).  ``"zero"``: the filtered *error* starts at
  0, the initial condition of Simulink's PID Controller block (its "Filter"
  initial condition defaults to 0): the derivative term is
  ``Kd N (e - x_f)`` with ``x_f' = N (e - x_f)``, ``x_f(0) = 0``, so a loop
  that starts with an error ``e(0)`` gets the kick ``Kd N e(0) exp(-N t)``
  (area ``Kd e(0)``) on top of the filtered derivative, as if the error had
  stepped from 0 to ``e(0)`` at ``t = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._validate import is_real
from ..channels import ATTITUDE_ALTITUDE, channels
from .base import Controller, ControlLaw, Gains, channel_gains, gain

__all__ = ["PID", "PIDGains", "PID_PRESETS", "READING_OPTIONS"]

_LOOPS = channels(ATTITUDE_ALTITUDE)
_CH = tuple((c.name, c.state, c.index) for c in _LOOPS)
"""(channel, state, state index) of the four loops, from the channel table."""

READING_OPTIONS = {
    "loop_output": ("wrench", "acceleration"),
    "b3": ("1/Izz", "l/Izz"),
    "gravity": ("tilt", "constant", "none"),
    "derivative": ("error", "measurement"),
    "form": ("parallel", "ideal"),
    "error_units": ("rad", "deg"),
    "filter_start": ("steady", "zero"),
}
"""Every discrete reading option of :class:`PID` -> its allowed values
(``derivative_filter``, a bandwidth or ``None``, is the one numeric option)."""




@dataclass(frozen=True)
class PIDGains(Gains):
    """Gains of the four PID loops (defaults: the thesis's APSO set, Table 5.5).

    Units: angle loops map rad (and rad/s, rad s) to ``U2, U3`` [N] and
    ``U4`` [N m]; the altitude loop maps m to ``U1`` [N].

    Attributes
    ----------
    roll_kp, roll_ki, roll_kd : float
        Roll loop (eq 4.8), output ``U2``.
    pitch_kp, pitch_ki, pitch_kd : float
        Pitch loop (eq 4.9), output ``U3``.
    yaw_kp, yaw_ki, yaw_kd : float
        Yaw loop (eq 4.10), output ``U4``.
    altitude_kp, altitude_ki, altitude_kd : float
        Altitude loop (eq 4.7), output ``U1`` (plus gravity compensation).

    Examples
    --------
    >>> PIDGains().roll_kp
    84.6
    >>> PIDGains.preset("trial_and_error").altitude_ki
    133.0
    """

    roll_kp: float = gain(84.6, "roll proportional gain [N/rad]")
    roll_ki: float = gain(0.49, "roll integral gain [N/(rad s)]")
    roll_kd: float = gain(34.53, "roll derivative gain [N s/rad]")
    pitch_kp: float = gain(85.39, "pitch proportional gain [N/rad]")
    pitch_ki: float = gain(2.15, "pitch integral gain [N/(rad s)]")
    pitch_kd: float = gain(35.45, "pitch derivative gain [N s/rad]")
    yaw_kp: float = gain(38.3, "yaw proportional gain [N m/rad]")
    yaw_ki: float = gain(0.38, "yaw integral gain [N m/(rad s)]")
    yaw_kd: float = gain(18.56, "yaw derivative gain [N m s/rad]")
    altitude_kp: float = gain(97.8, "altitude proportional gain [N/m]")
    altitude_ki: float = gain(1.6, "altitude integral gain [N/(m s)]")
    altitude_kd: float = gain(42.3, "altitude derivative gain [N s/m]")



_PID_TERMS = ("kp", "ki", "kd")
PID_PRESETS = {
    "trial_and_error": channel_gains(_PID_TERMS, roll=(6, 1.1, 4.5), pitch=(15, 0.9, 2.3),
                                     yaw=(4, 0.5, 2.6), altitude=(50, 133, 40)),
    "pso": channel_gains(_PID_TERMS, roll=(25.75, 0.3, 15.6), pitch=(85.55, 3.87, 9.64),
                         yaw=(40.91, 16.41, 25.63), altitude=(12.2, 0.14, 10.3)),
    "apso": channel_gains(_PID_TERMS, roll=(84.6, 0.49, 34.53), pitch=(85.39, 2.15, 35.45),
                          yaw=(38.3, 0.38, 18.56), altitude=(97.8, 1.6, 42.3)),
}
"""Table 5.5 of the thesis: name -> gains dict."""
PIDGains.PRESETS = PID_PRESETS


class PID(Controller):
    """Four decoupled PID loops, eqs 4.7-4.10 (altitude, roll, pitch, yaw).

    Parameters
    ----------
    gains : PIDGains or dict, optional
        Defaults to the thesis's APSO gains (Table 5.5).
    gravity : {"tilt", "constant", "none"}
        Hover compensation of the altitude loop (see the module docstring).
    derivative : {"error", "measurement"}
        ``"error"``: ``Kd (y_r' - y')`` as eqs 4.7-4.10; ``"measurement"``:
        ``-Kd y'`` (no derivative kick on reference changes).
    derivative_filter : float, optional
        Bandwidth ``N`` [rad/s] of a first-order filter on the derivative
        term (adds one state per loop).  ``None``: unfiltered (the rates are
        measured states).
    loop_output : {"acceleration", "wrench"}
        What the loop output is (module docstring): a commanded acceleration
        converted to ``U`` through ``m``, ``Ixx / l``, ``Iyy / l`` and
        ``1 / b3`` (the default: the gains are per unit of acceleration, so
        the same gains fly any airframe; the reading the reproduction uses),
        or ``U`` itself (eqs 4.7-4.10 as printed: gains in N and N m per rad,
        sized for the thesis's 650 g airframe, unstable on a 27 g Crazyflie).
    b3 : {"1/Izz", "l/Izz"}
        Yaw input gain used by ``loop_output="acceleration"``: eq 3.35's
        ``1/Izz`` or eq 3.45's ``l/Izz``.  Must be ``"1/Izz"`` for
        ``loop_output="wrench"`` (where it plays no role).
    form : {"parallel", "ideal"}
        ``Kp e + Ki int(e) + Kd e'`` (eq 4.6) or ``Kp (e + Ki int(e) + Kd e')``.
    error_units : {"rad", "deg"}
        Unit of the angle errors the gains multiply.
    filter_start : {"steady", "zero"}
        Initial state of the derivative filters (module docstring):
        ``"steady"`` (no start-up transient) or ``"zero"`` (Simulink's
        default, a derivative kick ``Kd e(0)``).  Must be ``"steady"``
        without ``derivative_filter``.
    output_limits : dict, optional
        Channel (``"roll"``, ``"pitch"``, ``"yaw"``, ``"altitude"``) ->
        ``(low, high)`` bounds of that loop's output.  The integrator of a
        saturated loop stops integrating in the direction that would push it
        further into saturation (conditional-integration anti-windup).

    Examples
    --------
    >>> import quadctl as qc
    >>> pid = qc.PID.preset("apso")
    >>> pid.gains.pitch_kd
    35.45
    >>> pid.state_names
    ('int_phi', 'int_theta', 'int_psi', 'int_z')
    """

    gains_type = PIDGains
    output = "wrench"

    def __init__(self, gains=None, *, gravity: str = "tilt", derivative: str = "error",
                 derivative_filter: float | None = None, output_limits: dict | None = None,
                 loop_output: str = "acceleration", b3: str = "1/Izz", form: str = "parallel",
                 error_units: str = "rad", filter_start: str = "steady"):
        super().__init__(gains)
        if gravity not in ("tilt", "constant", "none"):
            raise ValueError(f"gravity must be 'tilt', 'constant' or 'none', got {gravity!r}")
        if derivative not in ("error", "measurement"):
            raise ValueError(f"derivative must be 'error' or 'measurement', got {derivative!r}")
        for name, value in (("loop_output", loop_output), ("b3", b3), ("form", form),
                            ("error_units", error_units), ("filter_start", filter_start)):
            if value not in READING_OPTIONS[name]:
                raise ValueError(f"{name} must be one of {READING_OPTIONS[name]}, got {value!r}")
        if loop_output == "wrench" and b3 != "1/Izz":
            raise ValueError(f"b3={b3!r} only applies to loop_output='acceleration' (with "
                             "loop_output='wrench' the PID output is U4 itself)")
        if derivative_filter is not None:
            if not (is_real(derivative_filter) and np.isfinite(derivative_filter)
                    and derivative_filter > 0):
                raise ValueError(f"derivative_filter must be a positive bandwidth [rad/s] or None, "
                                 f"got {derivative_filter!r}")
            derivative_filter = float(derivative_filter)
        elif filter_start != "steady":
            raise ValueError(f"filter_start={filter_start!r} needs a derivative_filter "
                             "(without one there is no filter state)")
        limits = {}
        if output_limits is not None and not isinstance(output_limits, dict):
            raise TypeError(f"output_limits must be a dict channel -> (low, high), e.g. "
                            f"{{'altitude': (0.0, 15.0)}}, got {output_limits!r}")
        for ch, lim in (output_limits or {}).items():
            if ch not in ATTITUDE_ALTITUDE:
                raise ValueError(f"output_limits: unknown channel {ch!r}; channels are "
                                 f"{ATTITUDE_ALTITUDE}")
            try:
                lo, hi = (float(v) for v in lim)
            except (TypeError, ValueError):
                raise TypeError(f"output_limits[{ch!r}] must be a pair (low, high), got "
                                f"{lim!r}") from None
            if not lo < hi:
                raise ValueError(f"output_limits[{ch!r}] must have low < high, got {lim!r}")
            limits[ch] = (lo, hi)
        self.gravity = gravity
        self.derivative = derivative
        self.derivative_filter = derivative_filter
        self.output_limits = limits
        self.loop_output = loop_output
        self.b3 = b3
        self.form = form
        self.error_units = error_units
        self.filter_start = filter_start
        names = tuple(f"int_{s}" for _, s, _ in _CH)
        if derivative_filter is not None:
            names += tuple(f"dfilt_{s}" for _, s, _ in _CH)
        self.state_names = names


    def structure_key(self):
        return super().structure_key() + (
            self.gravity, self.derivative, self.derivative_filter,
            tuple(sorted(self.output_limits.items())), self.loop_output, self.b3, self.form,
            self.error_units, self.filter_start)

    def readings(self) -> dict:
        """The reading options of this PID (module docstring), name -> value.

        Returns
        -------
        dict

        Examples
        --------
        >>> PID(loop_output="acceleration").readings()["loop_output"]
        'acceleration'
        """
        return {"loop_output": self.loop_output, "b3": self.b3, "gravity": self.gravity,
                "derivative": self.derivative, "derivative_filter": self.derivative_filter,
                "form": self.form, "error_units": self.error_units,
                "filter_start": self.filter_start}

    def input_gain(self, channel: str, params=None) -> float:
        """What one loop's output is multiplied by on its way to its input ``U``.

        The degree reading's ``180/pi`` on an angle loop (``error_units="deg"``)
        times an acceleration output's conversion (``m``, ``Ixx / l``, ``Iyy /
        l``, ``Izz`` or ``Izz / l``, from ``params``); 1 for eqs 4.7-4.10 as
        printed.  The loop analysis multiplies the loop by it.

        Parameters
        ----------
        channel : {"roll", "pitch", "yaw", "altitude"}
        params : QuadrotorParams, optional
            What the controller believes (default Table 3.1).

        Returns
        -------
        float

        Examples
        --------
        >>> round(PID().input_gain("roll"), 6), PID(loop_output="wrench").input_gain("roll")
        (0.032609, 1.0)
        """
        from ..params import QuadrotorParams

        c = next((c for c in _LOOPS if c.name == channel), None)
        if c is None:
            raise ValueError(f"channel must be one of {[c.name for c in _LOOPS]}, got "
                             f"{channel!r}")
        p = QuadrotorParams() if params is None else params
        unit = c.scale if (self.error_units == "deg" and c.is_angle) else 1.0
        return unit * self._to_input(channel, 1.0, {n: getattr(p, n) for n in
                                                   ("mass", "Ixx", "Iyy", "Izz", "arm_length")})

    def _to_input(self, ch, v, P):
        """The loop output ``v`` as the channel's input (``loop_output``)."""
        if self.loop_output == "wrench":
            return v
        if ch == "altitude":
            return P["mass"] * v
        if ch == "yaw":
            b3 = 1.0 / P["Izz"] if self.b3 == "1/Izz" else P["arm_length"] / P["Izz"]
            return v / b3
        inertia = P["Ixx"] if ch == "roll" else P["Iyy"]
        return inertia / P["arm_length"] * v

    def law(self, model, x, xc, ref, k, pc):
        K = self.gains_type.symbols(k)
        P = model.param_dict(pc)
        u, xcd_int, xcd_f = [], [], []
        for i, (c, (ch, s, ix)) in enumerate(zip(_LOOPS, _CH)):
            y, dy = x[ix], x[ix + 1]
            e = ref(s, 0) - y
            ed = (ref(s, 1) - dy) if self.derivative == "error" else -dy
            if self.derivative_filter is not None:
                xf = xc[4 + i]
                xcd_f.append(self.derivative_filter * (ed - xf))
                ed = xf
            unit = c.scale if (self.error_units == "deg" and c.is_angle) else 1.0
            kp, ki, kd = (K[f"{ch}_{t}"] for t in _PID_TERMS)
            if self.form == "parallel":
                v = unit * (kp * e + ki * xc[i] + kd * ed)
            else:
                v = unit * kp * (e + ki * xc[i] + kd * ed)
            v = self._to_input(ch, v, P)
            if ch == "altitude":
                if self.gravity == "constant":
                    v = v + P["mass"] * P["g"]
                elif self.gravity == "tilt":
                    tilt = ca.fmax(ca.cos(x[0]) * ca.cos(x[2]), 0.2)
                    v = (v + P["mass"] * P["g"]) / tilt
            ie = e
            if ch in self.output_limits:
                lo, hi = self.output_limits[ch]
                pushing = ca.logic_or(ca.logic_and(v > hi, e > 0), ca.logic_and(v < lo, e < 0))
                ie = ca.if_else(pushing, 0.0, e)
                v = ca.fmin(ca.fmax(v, lo), hi)
            u.append(v)
            xcd_int.append(ie)
        # each loop drives its channel's input: U1 (altitude), U2 (roll), U3 (pitch), U4 (yaw)
        U = [None] * 4
        for c, v in zip(_LOOPS, u):
            U[c.input_index] = v
        U = ca.vertcat(*U)
        return ControlLaw(U, ca.vertcat(*xcd_int, *xcd_f))

    def initial_state(self, x0, ref0):
        """Initial controller state: integrators at zero, derivative filters
        as ``filter_start`` says.

        With ``derivative_filter`` set and ``filter_start="steady"``, each
        filter state starts at the unfiltered derivative term of its loop at
        ``t = 0`` (``r'(0) - y'(0)`` for ``derivative="error"``, ``-y'(0)``
        for ``"measurement"``), so the filter adds no start-up transient;
        with ``filter_start="zero"`` the filtered signal starts at 0, so the
        filter state (the derivative estimate ``N (e - x_f)``) starts at
        ``N e(0)`` (``N (r(0) - y(0))``, or ``-N y(0)`` on the measurement).

        Parameters
        ----------
        x0 : numpy.ndarray
            Initial plant state, shape ``(model.nx,)`` (rates in rad/s and
            m/s are read).
        ref0 : dict
            Reference channel -> tuple ``(r, r', ...)`` at ``t = 0``, as
            given by the simulator (see :meth:`Controller.initial_state`).

        Returns
        -------
        numpy.ndarray
            Shape ``(n_states,)``: ``int_phi, int_theta, int_psi, int_z``
            [rad s, rad s, rad s, m s], then the four filter states
            [rad/s, rad/s, rad/s, m/s] if any.

        Examples
        --------
        >>> import numpy as np
        >>> x0 = np.zeros(12); x0[1] = 0.5                  # rolling at 0.5 rad/s
        >>> ref0 = {c: (0.0, 0.0, 0.0, 0.0) for c in ("phi", "theta", "psi", "z", "x", "y")}
        >>> PID().initial_state(x0, ref0).tolist()
        [0.0, 0.0, 0.0, 0.0]
        >>> PID(derivative_filter=100.0).initial_state(x0, ref0)[4:].tolist()
        [-0.5, 0.0, 0.0, 0.0]
        >>> x0[0] = 0.25                                     # and rolled by 0.25 rad
        >>> PID(derivative_filter=100.0, filter_start="zero").initial_state(x0, ref0)[4:].tolist()
        [-25.0, 0.0, 0.0, 0.0]
        """
        xc = np.zeros(self.n_states)
        if self.derivative_filter is not None:
            for i, (_, s, ix) in enumerate(_CH):
                r = ref0.get(s, (0, 0))
                y, dy = x0[ix], x0[ix + 1]
                if self.filter_start == "steady":
                    # the filters at their steady value for the initial state
                    xc[4 + i] = (r[1] - dy) if self.derivative == "error" else -dy
                else:
                    # the filtered signal (error or -y) starts at 0: N (e(0) - 0)
                    sig = (r[0] - y) if self.derivative == "error" else -y
                    xc[4 + i] = self.derivative_filter * sig
        return xc
