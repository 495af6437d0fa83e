"""Backstepping control (thesis section 4.3, eqs 4.11-4.40), derived from the model.

States as eq 4.12: ``x1 = (phi, theta)``, ``x2 = x1'``, ``x3 = (psi, z)``,
``x4 = x3'``, ``x5 = (Omega1..Omega4)``.  The design is carried out on all
four channels at once (``A1..A4`` are diagonal, so it is the thesis's two
pairs side by side); with ``y = (phi, theta, psi, z)``:

1. ``z_{1,3} = y_d - y`` (eqs 4.15, 4.25), virtual rates
   ``v_{1,3} = y_d' + A_{1,3} z_{1,3}`` (eqs 4.18, 4.28).
2. ``z_{2,4} = v_{1,3} - y'`` (eqs 4.20, 4.30).  With ``y'' = F(x) + G(x) w``
   taken from the model (``w = (U2, U3, U4, U1) = (phi0, phi1)`` of eq 4.13,
   ``G = dy''/dw`` by ``ca.jacobian``), the virtual wrench is
   ``v_{2,4} = G^-1 (z_{1,3} + A_{2,4} z_{2,4} + v_{1,3}' - F)``
   (eqs 4.23, 4.33).  Unlike eq 4.11, ``F`` keeps everything the model has
   (Coriolis, gyroscopic, drag, gravity), so ``V' = -sum z_i^T A_i z_i``
   holds for the model exactly rather than for its simplification.
3. ``level="wrench"`` (four steps): the wrench command is ``v_{2,4}``.
   ``level="voltage"`` (five steps, eqs 4.34-4.40): the voltages ``u`` drive
   the last error to zero.  ``z5`` chooses its form:

   * ``z5="wrench"`` (default; the thesis's law as printed): eq 4.35's
     wrench error ``z5 = v_{2,4} - w(Omega)`` [N, N m], and eq 4.37's cross
     term ``G^T z_{2,4}`` in ``z5'``, so ``u`` makes
     ``z5' = -A5 z5 - G^T z_{2,4}`` and ``V5' = -sum_i z_i^T A_i z_i``.
     With ``G = diag(l/Ixx, l/Iyy, 1/Izz, c/m)`` that cross term is large in
     wrench units (``1/Izz = 77`` for Table 3.1): the 15-degree scenario asks
     for at most about 64 V, and for negative voltages (down to about
     -45 V) during its first 0.36 s; from 55 degrees it asks for about
     240 V.  ``QuadrotorModel(actuation="voltage")``'s supply clips negative
     voltages at 0 V (flagged as saturation); both runs converge, the
     55-degree one slowly in yaw.  This form scores closest to Tables
     5.6-5.9 (:mod:`quadctl.thesis.readings`), with ``A5 = I`` on an
     unbounded supply (``ideal_actuators=True``, eq 3.24 as printed).
   * ``z5="acceleration"`` (quadctl's variant): the last error in
     acceleration units, ``z5 = G (v_{2,4} - w(Omega))``: then
     ``z_{2,4}' = -z_{1,3} - A_{2,4} z_{2,4} + z5``, the cross term is
     ``z_{2,4}`` itself and ``u`` makes ``z5' = -A5 z5 - z_{2,4}``.  It is
     eq 4.36 with a weighted last term (``V5 = V4 + 1/2 z5w^T G^T G z5w``),
     ``V5' = -sum_i z_i^T A_i z_i`` holds exactly, and the 55-degree start
     asks for at most about 41 V, unclipped.

Every time derivative (``v_{1,3}'``, ``v_{2,4}'``, and ``J = dw/dOmega`` of eqs
4.38-4.39) is computed by automatic differentiation along the model's flow,
``d/dt e(x, t) = (de/dx) x'(x, u) + sum_k (de/dr^(k)) r^(k+1)``, with the
reference derivatives ``ref(ch, k)`` treated as functions of time whose
derivative is ``ref(ch, k + 1)``; nothing is typed by hand.

Algebraic loop.  ``v_{1,3}'`` never needs ``u``.  At the voltage level
``v_{2,4}`` depends on the rotor speeds (through ``Omega_r`` in ``F``), so
``v_{2,4}'`` contains ``(dv/dOmega) Omega'`` and ``Omega' = f0 + g3 u`` (eq
3.24) contains the control: an algebraic loop.  Because it is affine in
``u``, quadctl solves it exactly instead of dropping it: ``z5'`` is affine in
``u``, ``z5' = a(x) + B(x) u`` with ``B = d z5'/du = (dv/dOmega - J) g3``
(AD again, affinity checked), and ``u = B^-1 (z5'_target - a)``.  For a
model without the terms eq 4.11 drops (no gyroscopic term, so
``dv/dOmega = 0``) and ``z5="wrench"`` this is eq 4.40 verbatim,
``u = g3^-1 (J^-1 (G^T z_{2,4} + v_{2,4}' + A5 z5) - f0)`` (the tests check it).
At the wrench level the gyroscopic ``Omega_r`` depends on the command; it is
closed by the same symbolic fixed-point iteration as the sliding-mode law
(see :mod:`quadctl.controllers.derived`, the toolkit both laws share).

Guards (both documented where they act):

* ``cos(phi) cos(theta) = 0``: the altitude entry of ``G`` is bounded below
  by ``tilt_guard`` (0.2) times its hover value ``1/m``, as in the
  sliding-mode law; inactive below 78.5 degrees of combined tilt.
* a rotor speed of zero makes ``J = dw/dOmega = M diag(2 Omega)`` (eq
  4.40's inverse Jacobian) singular.  ``J`` is evaluated at
  ``max(Omega_i, rotor_guard Omega_hover)`` (``rotor_guard = 0.05``), so the
  commanded rotor accelerations stay finite when a rotor stops; above 5 % of
  the hover speed the law is exact.

``A5``: the thesis tunes ``A1..A4`` (Table 5.10) but gives no ``A5``.  It is
the rate [1/s] at which the last error ``z5`` is removed; quadctl's default
``A5 = diag(10, 10, 10, 10)`` is about 1.6 times the motor bandwidth of the
default parameters (time constant 0.16 s) and 2 to 10 times the outer
loops' rates, so the innermost loop is the fastest, as backstepping
presumes.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._validate import is_real
from .base import Gains, RefView, gain
from .derived import (DerivedLaw, is_identically_zero, params_vector,
                      reference_row, reference_samples, state_samples, time_derivative,
                      to_channels)

__all__ = ["Backstepping", "BacksteppingGains", "BACKSTEPPING_PRESETS", "LEVELS", "Z5_FORMS"]

LEVELS = ("voltage", "wrench")
"""Design levels: five steps to motor voltages, or four steps to the wrench."""
Z5_FORMS = ("wrench", "acceleration")
"""Forms of the last error at the voltage level: eq 4.35 as printed, or quadctl's."""




@dataclass(frozen=True)
class BacksteppingGains(Gains):
    """Diagonals of the backstepping matrices ``A1..A5`` (defaults: Table 5.10).

    All entries are rates [1/s].  ``A1`` (roll, pitch) and ``A3`` (yaw,
    altitude) shape the position-level errors, ``A2`` and ``A4`` the
    rate-level errors, ``A5`` the wrench error of the voltage-level design
    (``a5_1..a5_4`` act on the ``U2, U3, U4, U1`` entries of ``z5``, eq 4.35).

    Attributes
    ----------
    a1_phi, a1_theta : float
        ``A1``.  Table 5.10: diag(1, 1).
    a2_phi, a2_theta : float
        ``A2``.  Table 5.10: diag(2, 2).
    a3_psi, a3_z : float
        ``A3``.  Table 5.10: diag(0.5, 0.5).
    a4_psi, a4_z : float
        ``A4``.  Table 5.10: diag(5, 5).
    a5_1, a5_2, a5_3, a5_4 : float
        ``A5`` (not given by the thesis; see the module docstring): 10 each.

    Examples
    --------
    >>> BacksteppingGains().a4_z
    5.0
    >>> BacksteppingGains.preset("table_5_10").a5_1
    10.0
    """

    a1_phi: float = gain(1.0, "A1 roll [1/s]")
    a1_theta: float = gain(1.0, "A1 pitch [1/s]")
    a2_phi: float = gain(2.0, "A2 roll [1/s]")
    a2_theta: float = gain(2.0, "A2 pitch [1/s]")
    a3_psi: float = gain(0.5, "A3 yaw [1/s]")
    a3_z: float = gain(0.5, "A3 altitude [1/s]")
    a4_psi: float = gain(5.0, "A4 yaw [1/s]")
    a4_z: float = gain(5.0, "A4 altitude [1/s]")
    a5_1: float = gain(10.0, "A5 on the U2 error [1/s]")
    a5_2: float = gain(10.0, "A5 on the U3 error [1/s]")
    a5_3: float = gain(10.0, "A5 on the U4 error [1/s]")
    a5_4: float = gain(10.0, "A5 on the U1 error [1/s]")


    def matrices(self):
        """The diagonals in channel order ``(phi, theta, psi, z)``.

        Returns
        -------
        dict
            ``"outer"`` (A1, A3), ``"inner"`` (A2, A4) and ``"motor"`` (A5)
            as lists of 4 floats.

        Examples
        --------
        >>> BacksteppingGains().matrices()["inner"]
        [2.0, 2.0, 5.0, 5.0]
        """
        return {"outer": [self.a1_phi, self.a1_theta, self.a3_psi, self.a3_z],
                "inner": [self.a2_phi, self.a2_theta, self.a4_psi, self.a4_z],
                "motor": [self.a5_1, self.a5_2, self.a5_3, self.a5_4]}


BACKSTEPPING_PRESETS = {
    "table_5_10": dict(a1_phi=1.0, a1_theta=1.0, a2_phi=2.0, a2_theta=2.0, a3_psi=0.5,
                       a3_z=0.5, a4_psi=5.0, a4_z=5.0, a5_1=10.0, a5_2=10.0, a5_3=10.0,
                       a5_4=10.0),
}
"""Named gain sets: ``"table_5_10"`` is Table 5.10 with the documented ``A5``."""
BacksteppingGains.PRESETS = BACKSTEPPING_PRESETS


def _error_names(parts):
    """The tracking errors of a derivation: ``z1..z4``, and ``z5`` at the voltage level."""
    return ("z1", "z2", "z3", "z4") + (("z5",) if "z5" in parts else ())


class Backstepping(DerivedLaw):
    """Backstepping control of roll, pitch, yaw and altitude, derived from the model.

    See the module docstring for the derivation, the algebraic loop and the
    guards.

    Parameters
    ----------
    model : QuadrotorModel, optional
        The design model (its structure).  ``None``: design on the model the
        law is simulated with (for inspection: ``QuadrotorModel(actuation=
        "voltage")`` at the voltage level, the wrench model otherwise).
    gains : BacksteppingGains or dict, optional
        Defaults to Table 5.10 (with ``A5 = 10 I``).
    level : {"voltage", "wrench"}
        ``"voltage"``: the thesis's five-step design, output motor voltages
        (needs a model with ``actuation="voltage"``).  ``"wrench"``: four
        steps, output ``U1..U4``.
    omega_r_iterations : int
        Wrench level: fixed-point iterations closing the gyroscopic term.
    tilt_guard : float
        Lower bound on ``cos(phi) cos(theta)`` in the altitude input gain.
    rotor_guard : float
        Lower bound on the rotor speeds in ``J``, as a fraction of the hover
        speed (voltage level).
    z5 : {"wrench", "acceleration"}
        Form of the last backstepping error (voltage level, module
        docstring): eq 4.35's wrench error ``v_(2,4) - w`` (default, eqs
        4.35-4.40 as printed) or quadctl's ``G (v_(2,4) - w)``.
    saturation : {None, "priority"}
        ``"priority"``: the virtual wrench ``v_(2,4)`` (the command at the
        wrench level) is made feasible for the rotors with attitude priority
        before the last step (see :class:`~quadctl.controllers.derived.DerivedLaw`).

    Examples
    --------
    >>> bs = Backstepping(level="wrench")
    >>> bs.output, bs.gains.a2_phi
    ('wrench', 2.0)
    >>> Backstepping().output
    'voltage'
    >>> import numpy as np
    >>> tr = bs.lyapunov(np.zeros(12), {"phi": 0.1})          # V = z1^2 / 2 at the start
    >>> round(float(tr.V[0]), 6), bool(tr.dV[0] < 0)
    (0.01, True)
    """

    gains_type = BacksteppingGains
    state_names = ()

    def __init__(self, model=None, gains=None, *, level: str = "voltage",
                 omega_r_iterations: int = 2, tilt_guard: float = 0.2,
                 rotor_guard: float = 0.05, z5: str = "wrench", saturation=None):
        if z5 not in Z5_FORMS:
            raise ValueError(f"z5 must be one of {Z5_FORMS}, got {z5!r}")
        super().__init__(model, gains, omega_r_iterations=omega_r_iterations,
                         tilt_guard=tilt_guard, saturation=saturation)
        self.z5 = z5
        if level not in LEVELS:
            raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
        if level == "voltage" and self.model is not None and self.model.actuation != "voltage":
            raise ValueError("level='voltage' needs a design model with actuation='voltage', "
                             f"got actuation={self.model.actuation!r}")
        self.level = level
        self.output = level
        if not is_real(rotor_guard) or not (0 < rotor_guard <= 1.0):
            raise ValueError(f"rotor_guard must be in (0, 1], got {rotor_guard!r}")
        self.rotor_guard = float(rotor_guard)

    def structure_key(self):
        """Everything that changes the law's structure: level, iterations,
        guards, ``z5`` units and the design model's structure.

        Returns
        -------
        tuple

        Examples
        --------
        >>> Backstepping().structure_key() == Backstepping(level="wrench").structure_key()
        False
        """
        return super().structure_key() + (self.level, self.rotor_guard, self.z5)

    # -- derivation -------------------------------------------------------------
    def default_design_model(self):
        """The design model when none is given: the voltage or the wrench level.

        Returns
        -------
        QuadrotorModel
        """
        from ..model import QuadrotorModel

        return QuadrotorModel(actuation="voltage" if self.level == "voltage" else "wrench")

    def design_model(self, model=None):
        """The model the law is derived on (see :meth:`DerivedLaw.design_model`).

        Parameters
        ----------
        model : QuadrotorModel, optional

        Returns
        -------
        QuadrotorModel

        Raises
        ------
        ValueError
            At ``level="voltage"`` for a model without voltage actuation.
        """
        dm = super().design_model(model)
        if self.level == "voltage" and dm.actuation != "voltage":
            raise ValueError("Backstepping(level='voltage') drives motor voltages and needs "
                             "QuadrotorModel(actuation='voltage'); use level='wrench' for a "
                             f"model with actuation={dm.actuation!r}")
        return dm

    def derive(self, model, x, R, k, p, omega_r=None, *, u=None):
        """All steps of the design (module docstring).

        Parameters
        ----------
        model : QuadrotorModel
            The design model.
        x, R, k, p : casadi.SX
            See :meth:`DerivedLaw.derive`.
        omega_r : casadi.SX, optional
            Wrench level: ``Omega_r`` to use instead of the fixed point.
        u : casadi.SX, optional
            Input symbol in the model's units (the voltages at the voltage
            level), used to express the derivatives along the flow; created
            if ``None``.

        Returns
        -------
        cmd : casadi.SX
            Voltages or the wrench.
        parts : dict
            ``z1..z4`` (``z5``), ``v1..v4``, their derivatives, ``G``, ``J``...
        """
        dm = model
        K = self.gains_type.symbols(k)
        A = {n: ca.vertcat(*[K[g] for g in names]) for n, names in (
            ("outer", ("a1_phi", "a1_theta", "a3_psi", "a3_z")),
            ("inner", ("a2_phi", "a2_theta", "a4_psi", "a4_z")),
            ("motor", ("a5_1", "a5_2", "a5_3", "a5_4")))}
        if u is None:
            u = ca.SX.sym("u", 4)
        Uflow, om, _ = dm.actuate(x, u, p)
        xdot = dm.dynamics(x, Uflow, om, p, None, u=u)
        chans = self.law_channels
        y = ca.vertcat(*[x[c.index] for c in chans])
        dy = ca.vertcat(*[x[c.rate_index] for c in chans])
        rows = [reference_row(c) for c in chans]
        r = [ca.vertcat(*[R[i, o] for i in rows]) for o in range(RefView.ORDERS)]
        # steps 1 and 3
        z13 = r[0] - y
        v13 = r[1] + A["outer"] * z13
        v13_dot = time_derivative(v13, x, xdot, R)
        if ca.depends_on(v13_dot, u):
            raise ValueError("v1'/v3' depend on the control in this model (unexpected: the "
                             "angle and altitude kinematics must be x1' = x2, x3' = x4)")
        z24 = v13 - dy
        # steps 2 and 4
        split = self.affine_split(dm, x, p)
        Gs = split["g_guarded"]
        vacc = z13 + A["inner"] * z24 + v13_dot          # the accelerations asked for

        parts = {"z1": z13[0:2], "z2": z24[0:2], "z3": z13[2:4], "z4": z24[2:4],
                 "v1": v13[0:2], "v3": v13[2:4], "v1_dot": v13_dot[0:2],
                 "v3_dot": v13_dot[2:4], "z13": z13, "z24": z24, "u_sym": u, "xdot": xdot,
                 "G": Gs}
        if self.level == "wrench":
            U, _ = self.solve_wrench(dm, x, p, vacc, omega_r, split=split)
            w = to_channels(U)
            parts.update({"v2": w[0:2], "v4": w[2:4], "wstar": w})
            # derivatives of the commands along the flow need the applied wrench
            parts["wstar_dot"] = time_derivative(w, x, xdot, R)
            parts.update({"v2_dot": parts["wstar_dot"][0:2], "v4_dot": parts["wstar_dot"][2:4]})
            return U, parts
        # step 5 (voltage level): rotor speeds are states, Omega_r is measured
        P = dm.param_dict(p)
        W = x[12:16]
        wstar = to_channels(self.solve_wrench(dm, x, p, vacc, split=split)[0])  # measured Omega_r
        wstar_dot = time_derivative(wstar, x, xdot, R)
        w_act = to_channels(Uflow)                     # the model's wrench of the rotor speeds
        Om = ca.SX.sym("Omega", 4)
        Pm = dm.mixer(Om**2, p)                         # eq 3.26, unclipped
        Jsym = ca.jacobian(to_channels(Pm), Om)        # eqs 4.38-4.39 by AD
        hover = ca.sqrt(P["mass"] * P["g"] / (4 * P["Kf"]))
        Wsafe = ca.fmax(W, self.rotor_guard * hover)
        J = ca.substitute(Jsym, Om, Wsafe)
        z5w = wstar - w_act
        Jw = wstar_dot - ca.mtimes(J, xdot[12:16])     # d/dt (v_(2,4) - w(Omega))
        if self.z5 == "wrench":
            # eq 4.35 literally: z5 in N and N m, cross term G^T z_(2,4) (eq 4.37)
            z5, z5_dot = z5w, Jw
            target = -A["motor"] * z5 - ca.mtimes(Gs.T, z24)
        else:
            # z5 as the acceleration error G (v_(2,4) - w): z_(2,4)' = -z_(1,3) - A2 z_(2,4) + z5
            q = ca.SX.sym("q", 4)
            Gdot_q = time_derivative(ca.mtimes(Gs, q), x, xdot, R)
            z5 = ca.mtimes(Gs, z5w)
            z5_dot = ca.substitute(Gdot_q, q, z5w) + ca.mtimes(Gs, Jw)
            target = -A["motor"] * z5 - z24
        Hs = ca.jacobian(ca.jacobian(z5_dot, u), u)
        if not is_identically_zero(Hs, [x, p, u, ca.vec(R)], dm):
            raise ValueError("z5' is not affine in the motor voltages: the motor model must be "
                             "Omega' = f0(Omega) + g3 u (eq 3.24)")
        B = ca.jacobian(z5_dot, u)
        a = ca.substitute(z5_dot, u, ca.SX.zeros(4))
        volts = ca.solve(B, target - a)
        parts.update({"v2": wstar[0:2], "v4": wstar[2:4], "wstar": wstar,
                      "wstar_dot": wstar_dot, "v2_dot": wstar_dot[0:2],
                      "v4_dot": wstar_dot[2:4], "z5": z5, "z5_wrench": z5w, "J": J, "B": B,
                      "J1": J[0:2, :], "J2": J[2:4, :]})
        return volts, parts

    def law_signals(self, parts) -> dict:
        """Signals ``V`` and ``z1..z4`` (and ``z5``).

        Parameters
        ----------
        parts : dict
            As returned by :meth:`derive`.

        Returns
        -------
        dict
        """
        sig = {"V": self._lyap_expr(parts)}
        sig.update({n: parts[n] for n in _error_names(parts)})
        return sig

    def lyapunov_terms(self, parts) -> dict:
        """``0.5 |z_i|^2`` for ``z1..z4`` (and ``z5``), eqs 4.16, 4.21, 4.36.

        Parameters
        ----------
        parts : dict
            As returned by :meth:`derive`.

        Returns
        -------
        dict
        """
        return {n: 0.5 * ca.sumsqr(parts[n]) for n in _error_names(parts)}

    def _lyap_expr(self, parts):
        return sum(self.lyapunov_terms(parts).values())

    # -- inspection ---------------------------------------------------------------
    def named(self, model=None, omega_r: str = "closed"):
        """:meth:`derive` in the named symbols, with the input symbols ``S["u"]``.

        Parameters
        ----------
        model : QuadrotorModel, optional
        omega_r : {"closed"}
            Backstepping prints the fixed point (wrench level) or the
            measured rotor speeds (voltage level); only ``"closed"``.

        Returns
        -------
        dm, S, cmd, parts
            As :meth:`DerivedLaw.named`.
        """
        if omega_r != "closed":
            raise ValueError(f"Backstepping prints the closed-loop Omega_r only; "
                             f"omega_r must be 'closed', got {omega_r!r}")
        dm = self.design_model(model)
        S = self.symbols(dm)
        u, parts = self.derive(dm, S["x"], S["R"], S["k"], S["p"], u=S["u"])
        return dm, S, u, parts

    def expression(self, channel: str, *, omega_r: str = "closed", model=None):
        """The derived command as a CasADi expression.

        Parameters
        ----------
        channel : str
            Wrench level: ``"roll"``, ``"pitch"``, ``"yaw"``, ``"altitude"``
            (or ``"phi"``...; the commands ``U2, U3, U4, U1``).  Voltage level:
            additionally ``"v1".."v4"`` / ``"motor1".."motor4"`` for the motor
            voltages; a channel name then gives its virtual wrench
            ``v_{2,4}`` entry (eqs 4.23, 4.33).
        omega_r : {"closed"}
            See :meth:`named`.
        model : QuadrotorModel, optional

        Returns
        -------
        casadi.SX
            In the named symbols of :meth:`symbols`.

        Examples
        --------
        >>> e = Backstepping(level="wrench").expression("altitude")
        >>> "a4_z" in str(e)
        True
        """
        dm, S, u, parts = self.named(model, omega_r)
        motor = {"v1": 0, "v2": 1, "v3": 2, "v4": 3, "motor1": 0, "motor2": 1, "motor3": 2,
                 "motor4": 3}
        if channel in motor:
            if self.level != "voltage":
                raise ValueError(f"channel {channel!r} is a motor voltage; this design has "
                                 f"level={self.level!r}")
            return u[motor[channel]]
        i = self.channel_position(channel)
        return parts["wstar"][i]

    def function(self, *, omega_r: str = "closed", model=None) -> ca.Function:
        """The derived command and the virtual controls as a named CasADi Function.

        Parameters
        ----------
        omega_r : {"closed"}
            See :meth:`named`.
        model : QuadrotorModel, optional

        Returns
        -------
        casadi.Function
            ``f(x, R, k, p, u) -> (cmd, v1, v2, v3, v4, v1_dot, v2_dot, v3_dot,
            v4_dot, z1, z2, z3, z4[, z5, J], V)`` where ``u`` is the applied
            input (the voltages, or the wrench at the wrench level), needed
            by ``v2_dot``/``v4_dot`` only; ``z5`` and ``J = dw/dOmega`` (eqs
            4.38-4.39, rows ``U2, U3, U4, U1``) at the voltage level.

        Examples
        --------
        >>> Backstepping(level="wrench").function().name_out()[:3]
        ['cmd', 'v1', 'v2']
        """
        dm, S, u, parts = self.named(model, omega_r)
        names = ["v1", "v2", "v3", "v4", "v1_dot", "v2_dot", "v3_dot", "v4_dot",
                 "z1", "z2", "z3", "z4"]
        if self.level == "voltage":
            names += ["z5", "J"]
        outs = [u] + [parts[n] for n in names] + [self._lyap_expr(parts)]
        return ca.Function("backstepping", [S["x"], S["R"], S["k"], S["p"], S["u"]], outs,
                           ["x", "R", "k", "p", "u"], ["cmd"] + names + ["V"])

    def describe(self, model=None, max_chars: int = 4000) -> str:
        """Readable text of the derived design.

        Parameters
        ----------
        model : QuadrotorModel, optional
        max_chars : int
            Expressions longer than this are summarised by their size.

        Returns
        -------
        str

        Examples
        --------
        >>> "v1 = " in Backstepping(level="wrench").describe()
        True
        """
        dm, S, u, parts = self.named(model)

        def txt(e):
            s = str(ca.simplify(e))
            if len(s) > max_chars:
                f = ca.Function("f", [S["x"], S["R"], S["k"], S["p"], S["u"]], [e])
                return f"<expression of {f.n_instructions()} operations>"
            return s

        lines = [f"Backstepping ({self.level} level, {4 if self.level == 'wrench' else 5} steps), "
                 f"derived from {dm!r}",
                 "x1 = (phi, theta), x2 = x1', x3 = (psi, z), x4 = x3'"
                 + (", x5 = (Omega1..Omega4)" if self.level == "voltage" else "")]
        for n in ("z1", "v1", "z2", "v1_dot", "v2", "z3", "v3", "z4", "v3_dot", "v4"):
            e = parts[n]
            lines.append(f"{n} = [{txt(e[0])}, {txt(e[1])}]")
        if self.level == "voltage":
            lines.append(f"z5 = v_(2,4) - w(Omega) = {txt(parts['z5'])}")
            lines.append(f"J = dw/dOmega (at max(Omega, {self.rotor_guard:g} Omega_hover)) = "
                         f"{txt(parts['J'])}")
            for i, n in enumerate(dm.input_names):
                lines.append(f"motor voltage {n} = {txt(u[i])}")
        else:
            for i, c in enumerate(self.law_channels):
                lines.append(f"{c.input} ({c.name}) = {txt(parts['wstar'][i])}")
        return "\n".join(lines)

    # -- numeric evaluation ---------------------------------------------------------
    def virtual_controls(self, x, ref=None, *, u=None, params=None, model=None) -> dict:
        """The virtual controls, their derivatives and the errors at samples.

        Parameters
        ----------
        x : SimulationResult or array_like, shape (n, nx)
        ref : Scenario or dict, optional
            As :meth:`lyapunov`.
        u : array_like, shape (n, 4), optional
            Applied inputs (needed by ``v2_dot``, ``v4_dot``); default: the
            result's ``u`` (voltages, or the wrench at the wrench level).
        params : QuadrotorParams, optional
        model : QuadrotorModel, optional

        Returns
        -------
        dict
            ``"v1".."v4"``, ``"v1_dot".."v4_dot"``, ``"z1".."z4"`` -> arrays
            ``(n, 2)``; ``"cmd"`` (and ``"z5"``) -> ``(n, 4)``; ``"J"`` ->
            ``(n, 4, 4)`` (voltage level); ``"V"`` -> ``(n,)``.

        Examples
        --------
        >>> import numpy as np
        >>> out = Backstepping(level="wrench").virtual_controls(np.zeros((1, 12)), {"phi": 0.1})
        >>> out["v1"].round(3).tolist()
        [[0.1, 0.0]]
        """
        dm = self.design_model(model)
        X, t, result = state_samples(x, dm.nx)
        n = X.shape[0]
        Rn = reference_samples(ref, n, t, result)
        p = params_vector(params, result.params if result is not None else dm.params)
        if u is None:
            u = result.u if result is not None else np.zeros((n, 4))
        Uin = np.asarray(u, dtype=float).reshape(n, 4)
        f = self.function(model=dm)
        xs, Rv, ks, ps, us = (ca.SX.sym(nm, *f.size_in(i)) for i, nm in
                              enumerate(("x", "R", "k", "p", "u")))
        fv = ca.Function("bs_vc", [xs, ca.vec(Rv), ks, ps, us], f(xs, Rv, ks, ps, us))
        Rf = Rn.transpose(0, 2, 1).reshape(n, -1).T
        res = fv.map(n)(X.T, Rf, self.gains.to_vector(), p, Uin.T)
        names = f.name_out()
        out = {}
        for nm, r in zip(names, res):
            a = np.asarray(r).T
            if nm == "J":
                a = a.reshape(n, 4, 4).transpose(0, 2, 1)
            out[nm] = a.ravel() if nm == "V" else a
        return out

    def __repr__(self):
        g = ", ".join(f"{k}={v:g}" for k, v in self.gains.to_dict().items())
        return f"Backstepping(level={self.level!r}, {g})"
