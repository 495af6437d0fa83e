"""Sliding-mode control (thesis section 4.4, eqs 4.41-4.54), derived from the model.

Nothing of the law is typed in.  For each channel ``y`` (roll ``phi`` -> ``U2``,
pitch ``theta`` -> ``U3``, yaw ``psi`` -> ``U4``, altitude ``z`` -> ``U1``) the
second derivative ``y''`` is taken from the model's own symbolic
expressions (:meth:`~quadctl.model.QuadrotorModel.rotational_acceleration`,
:meth:`~quadctl.model.QuadrotorModel.translational_acceleration`), split
into ``y'' = f(x) + g(x) u`` with ``g = d y''/du`` (``ca.jacobian``) and
``f = y''|_{u=0}``, after checking that ``d^2 y''/du^2`` is identically zero
(structurally, else numerically at random points; a ``ValueError`` names the
channel otherwise).  So the law follows the model when it changes: other
parameters (they are symbols), drag (``kt_*``, ``kr_*`` enter ``f``), or
``fidelity="exact"`` (then ``g`` couples roll, pitch and yaw and the three
angular commands are solved together, ``u = G^-1 (v - f)``).

Signs.  Every channel uses ``e = y_d - y`` and ``s = c e + e'``.  The thesis
writes the altitude error as ``e = z - z_d`` (eq 4.51), but its altitude law
4.54 is written in chapter 3's NED frame (``z'' = g - U1 cos(phi)cos(theta)/m``,
eq 3.40), where ``z_ned - z_d,ned = z_d - z`` in our z-up frame: the thesis's
altitude law *is* ``e = z_d - z`` once written z-up, and the two conventions
give the same command.  With the exponential reaching law (eq 4.46)

    ``u = g^-1 (y_d'' + c e' + k1 sw(s) + k2 s - f)``

one gets ``s' = c e' + y_d'' - f - g u = -k1 sw(s) - k2 s`` exactly.

Gyroscopic term and singularity guard.  As every derived law (see
:mod:`quadctl.controllers.derived`): ``f`` and ``g`` are derived with
``Omega_r`` as a free symbol, closed by a symbolic fixed-point iteration at
the wrench level (``omega_r_iterations``, default 2) and measured at the
voltage level; the altitude gain ``cos(phi) cos(theta) / m`` is bounded below
by ``tilt_guard`` (0.2) times its hover value, which caps ``U1`` at five times
the level-flight value for the same acceleration demand; below 78.5 degrees
of combined tilt the guard is inactive and the law is eq 4.54 exactly.  (In
the exact-fidelity model the angular input matrix is singular at
``theta = 90`` degrees, where the simulator stops anyway.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from .._validate import is_real
from .base import Gains, channel_gains, gain
from .derived import LAW_CHANNELS, DerivedLaw, LyapunovTrace

__all__ = ["SlidingMode", "SMCGains", "SMC_PRESETS", "LyapunovTrace", "SWITCHING", "ERROR_UNITS"]

CHANNELS: tuple[str, ...] = tuple(c.name for c in LAW_CHANNELS)
"""Controlled channels (roll, pitch, yaw, altitude), the order of all per-channel vectors."""
SWITCHING = ("sign", "saturation", "tanh")
"""Switching functions ``sw(s)`` of the reaching law."""
ERROR_UNITS = ("rad", "deg")
"""Units the angle channels' law is written in (``error_units``)."""


# =============================================================================
# gains
# =============================================================================


@dataclass(frozen=True)
class SMCGains(Gains):
    """Sliding-surface slopes and reaching-law gains (defaults: Table 5.15).

    Each channel has ``s = c e + e'`` and the reaching law
    ``s' = -k1 sw(s) - k2 s`` (eq 4.46).  All gains act on accelerations
    (the law divides by the model's input gain), so they do not depend on the
    airframe's size.

    Attributes
    ----------
    roll_c, roll_k1, roll_k2 : float
        Roll: ``c`` [1/s], ``k1`` [rad/s^2], ``k2`` [1/s].  Table 5.15: 4.5, 0.6, 1.95.
    pitch_c, pitch_k1, pitch_k2 : float
        Pitch.  Table 5.15: 2.2, 12.09, 4.5.
    yaw_c, yaw_k1, yaw_k2 : float
        Yaw.  Table 5.15: 30.8, 1.25, 1.5.
    altitude_c, altitude_k1, altitude_k2 : float
        Altitude: ``c`` [1/s], ``k1`` [m/s^2], ``k2`` [1/s].  Table 5.15: 600, 8.5, 0.5.

    Examples
    --------
    >>> SMCGains().yaw_c
    30.8
    >>> SMCGains.preset("table_5_15").altitude_c
    600.0
    """

    roll_c: float = gain(4.5, "roll sliding-surface slope [1/s]")
    roll_k1: float = gain(0.6, "roll switching gain [rad/s^2]")
    roll_k2: float = gain(1.95, "roll proportional reaching gain [1/s]")
    pitch_c: float = gain(2.2, "pitch sliding-surface slope [1/s]")
    pitch_k1: float = gain(12.09, "pitch switching gain [rad/s^2]")
    pitch_k2: float = gain(4.5, "pitch proportional reaching gain [1/s]")
    yaw_c: float = gain(30.8, "yaw sliding-surface slope [1/s]")
    yaw_k1: float = gain(1.25, "yaw switching gain [rad/s^2]")
    yaw_k2: float = gain(1.5, "yaw proportional reaching gain [1/s]")
    altitude_c: float = gain(600.0, "altitude sliding-surface slope [1/s]")
    altitude_k1: float = gain(8.5, "altitude switching gain [m/s^2]")
    altitude_k2: float = gain(0.5, "altitude proportional reaching gain [1/s]")



SMC_PRESETS = {
    "table_5_15": channel_gains(("c", "k1", "k2"), roll=(4.5, 0.6, 1.95), pitch=(2.2, 12.09, 4.5),
                                yaw=(30.8, 1.25, 1.5), altitude=(600.0, 8.5, 0.5)),
}
"""Named SMC gain sets: ``"table_5_15"`` is the thesis's Table 5.15 (APSO)."""
SMCGains.PRESETS = SMC_PRESETS


# =============================================================================
# the controller
# =============================================================================
class SlidingMode(DerivedLaw):
    """Sliding-mode control of roll, pitch, yaw and altitude, derived from the model.

    See the module docstring for the derivation, the sign convention, the
    treatment of the gyroscopic term and the singularity guard.

    Parameters
    ----------
    model : QuadrotorModel, optional
        The design model (its structure: fidelity, actuation, actuator
        idealisation).  ``None``: design on the model the law is simulated
        with.  Its parameters only serve :meth:`expression`,
        :meth:`lyapunov` and friends; in a simulation the law uses the
        parameters the simulator says the controller believes.
    gains : SMCGains or dict, optional
        Defaults to Table 5.15.
    switching : {"sign", "saturation", "tanh"}
        ``sw(s)``: ``sign(s)`` (eq 4.47), ``sat(s / boundary_layer)`` or
        ``tanh(s / boundary_layer)``.
    boundary_layer : float or dict, optional
        Width ``phi`` of the boundary layer in units of ``s`` (rad/s for the
        angles, m/s for altitude); a float for all channels or a dict
        channel -> width.  Ignored by ``"sign"``.  Default 0.05.
    omega_r_iterations : int
        Fixed-point iterations closing the gyroscopic term at the wrench
        level (module docstring).  0 uses ``Omega_r = 0``.
    tilt_guard : float
        Lower bound on ``cos(phi) cos(theta)`` in the altitude input gain,
        in ``(0, 1]``.
    saturation : {None, "priority"}
        ``"priority"``: command only a wrench the rotors can deliver
        (attitude priority, see :class:`~quadctl.controllers.derived.DerivedLaw`).
    error_units : {"rad", "deg"}
        Units of the angle channels' law (a reading: the thesis does not
        say).  ``"rad"``: eqs 4.42-4.50 in SI units (as printed).  ``"deg"``:
        the same law with the angles, rates and accelerations in degrees
        (a Simulink model built in degrees): with ``S = 180 / pi``,
        ``e_D = S e``, ``s_D = S s`` and the commanded acceleration
        ``v_D = S (y_d'' + c e' + k2 s) + k1 sw(s_D)`` [deg/s^2], i.e.
        ``v = y_d'' + c e' + (k1 / S) sw(S s) + k2 s`` [rad/s^2]: Table
        5.15's ``k1`` then acts in deg/s^2 and the boundary layer in deg/s.
        The altitude law is in metres either way.

    Examples
    --------
    >>> import numpy as np
    >>> smc = SlidingMode(switching="saturation", boundary_layer=0.1)
    >>> smc.gains.roll_c, smc.output
    (4.5, 'wrench')
    >>> "Ixx" in smc.describe()
    True
    >>> sorted(str(s) for s in __import__("casadi").symvar(smc.expression("yaw")))[:3]
    ['Ixx', 'Ixy', 'Ixz']
    >>> m = smc.design_model()
    >>> U = smc.function()(m.hover_state(4.0), np.c_[[0, 0, 0, 4, 0, 0], np.zeros((6, 4))],
    ...                    smc.gains.to_vector(), m.params.to_vector(), 0.0)
    >>> np.round(np.asarray(U).ravel(), 4).tolist()          # hover: U1 = m g
    [6.3765, 0.0, 0.0, 0.0]
    >>> bool(SlidingMode().lyapunov(np.zeros(12), {"phi": 0.1}).dV[0] < 0)
    True
    """

    gains_type = SMCGains
    output = "wrench"
    state_names = ()
    function_name = "smc_wrench"

    def __init__(self, model=None, gains=None, *, switching: str = "sign",
                 boundary_layer=0.05, omega_r_iterations: int = 2, tilt_guard: float = 0.2,
                 saturation=None, error_units: str = "rad"):
        super().__init__(model, gains, omega_r_iterations=omega_r_iterations,
                         tilt_guard=tilt_guard, saturation=saturation)
        if switching not in SWITCHING:
            raise ValueError(f"switching must be one of {SWITCHING}, got {switching!r}")
        if error_units not in ERROR_UNITS:
            raise ValueError(f"error_units must be one of {ERROR_UNITS}, got {error_units!r}")
        self.switching = switching
        self.error_units = error_units
        if isinstance(boundary_layer, dict):
            unknown = set(boundary_layer) - set(CHANNELS)
            if unknown:
                raise ValueError(f"boundary_layer: unknown channel(s) {sorted(unknown)}; "
                                 f"channels are {CHANNELS}")
            layer = {c: boundary_layer.get(c, 0.05) for c in CHANNELS}
        else:
            layer = {c: boundary_layer for c in CHANNELS}
        for c, v in layer.items():
            if not is_real(v) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"boundary_layer[{c!r}] must be a positive float, got {v!r}")
        self.boundary_layer = {c: float(v) for c, v in layer.items()}

    def structure_key(self):
        """Everything that changes the law's structure: switching, boundary
        layer, iterations, guard and the design model's structure.

        Returns
        -------
        tuple

        Examples
        --------
        >>> SlidingMode().structure_key() == SlidingMode(switching="tanh").structure_key()
        False
        """
        return super().structure_key() + (
            self.switching, tuple(sorted(self.boundary_layer.items())), self.error_units)

    # -- derivation -----------------------------------------------------------
    def _switch(self, s, ch):
        if self.switching == "sign":
            return ca.sign(s)
        phi = self.boundary_layer[ch]
        if self.switching == "saturation":
            return ca.fmin(ca.fmax(s / phi, -1.0), 1.0)
        return ca.tanh(s / phi)

    def derive(self, model, x, R, k, p, omega_r=None):
        """The sliding-mode law: ``u = g^-1 (y_d'' + c e' + k1 sw(s) + k2 s - f)``.

        Parameters
        ----------
        model : QuadrotorModel
        x, R, k, p : casadi.SX
        omega_r : casadi.SX, optional
            See :meth:`DerivedLaw.derive`.

        Returns
        -------
        U : casadi.SX
        parts : dict
            ``"e"``, ``"de"``, ``"s"``, ``"v"`` per channel, ``"f"``, ``"g"``,
            ``"Omega_r"``.
        """
        K = self.gains_type.symbols(k)
        split = self.affine_split(model, x, p)
        e, de, s, v = [], [], [], []
        for c in self.law_channels:
            ch = c.name
            ei, dei, ddr = self.tracking_error(x, R, c)
            si = K[f"{ch}_c"] * ei + dei
            # error_units="deg": the law in degrees, v = v_D / S (see the class docstring)
            S = c.scale if (self.error_units == "deg" and c.is_angle) else 1.0
            vi = ddr + K[f"{ch}_c"] * dei + K[f"{ch}_k1"] / S * self._switch(S * si, ch) \
                + K[f"{ch}_k2"] * si
            e.append(ei), de.append(dei), s.append(si), v.append(vi)
        U, parts = self.solve_wrench(model, x, p, ca.vertcat(*v), omega_r, split=split)
        parts.update({"e": ca.vertcat(*e), "de": ca.vertcat(*de), "s": ca.vertcat(*s)})
        return U, parts

    def law_signals(self, parts) -> dict:
        """Signals ``s_<channel>`` (sliding variables) and ``e_<channel>``.

        Parameters
        ----------
        parts : dict
            As returned by :meth:`derive`.

        Returns
        -------
        dict
        """
        sig = {f"s_{c}": parts["s"][i] for i, c in enumerate(CHANNELS)}
        sig.update(super().law_signals(parts))
        return sig

    def lyapunov_terms(self, parts) -> dict:
        """``V_i = 0.5 (e_i^2 + s_i^2)`` per channel (eq 4.45).

        Parameters
        ----------
        parts : dict
            As returned by :meth:`derive`.

        Returns
        -------
        dict
        """
        e, s = parts["e"], parts["s"]
        return {c: 0.5 * (e[i] ** 2 + s[i] ** 2) for i, c in enumerate(CHANNELS)}

    # -- inspection -------------------------------------------------------------
    def _describe_title(self):
        return f"Sliding-mode control (switching = {self.switching})"

    def _describe_channel(self, channel):
        y = channel.state
        return [f"  e = {y}_d - {y},  s = {channel.name}_c e + e'"]

    def _describe_notes(self):
        sw = {"sign": "sign(s)", "saturation": "fmin(fmax(s/phi, -1), 1)",
              "tanh": "tanh(s/phi)"}[self.switching]
        notes = [f"sw(s) = {sw}"]
        if self.error_units == "deg":
            notes.append("angle law in degrees: v = y_d'' + c e' + (k1/S) sw(S s) + k2 s, "
                         "S = 180/pi")
        return notes

    # -- numeric evaluation -------------------------------------------------------
    def sliding_surface(self, result, ref=None, *, model=None) -> dict:
        """The sliding variable ``s = c e + e'`` of each channel over time.

        Parameters
        ----------
        result : SimulationResult or array_like, shape (n, nx)
        ref : Scenario or dict, optional
            References (see :meth:`lyapunov`); default: the result's.
        model : QuadrotorModel, optional

        Returns
        -------
        dict
            Channel (``"roll", "pitch", "yaw", "altitude"``) -> array ``(n,)``.

        Examples
        --------
        >>> import numpy as np
        >>> s = SlidingMode().sliding_surface(np.zeros((1, 12)), {"z": 1.0})
        >>> float(s["altitude"][0])
        600.0
        """
        S = self.evaluate("s", result, ref, model=model)["s"]
        return {c: S[:, i] for i, c in enumerate(CHANNELS)}

    def __repr__(self):
        g = ", ".join(f"{k}={v:g}" for k, v in self.gains.to_dict().items())
        extra = "" if self.switching == "sign" else \
            f", boundary_layer={self.boundary_layer}"
        if self.error_units != "rad":
            extra += f", error_units={self.error_units!r}"
        return f"SlidingMode(switching={self.switching!r}{extra}, {g})"
