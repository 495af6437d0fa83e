r"""Adaptive backstepping and integral sliding mode, derived from the model.

Both laws are built on :class:`~quadctl.controllers.derived.DerivedLaw` like
:class:`~quadctl.Backstepping` and :class:`~quadctl.SlidingMode` (the affine
split ``y'' = F(x) + G(x) w``, time derivatives along the flow, the
``Omega_r`` fixed point, the tilt guard), and add controller states that the
compiled closed loop integrates.

Adaptive backstepping (:class:`AdaptiveBackstepping`)
------------------------------------------------------
Backstepping (:mod:`quadctl.controllers.backstepping`, wrench level) with
Lyapunov-based estimates of what the law does not know (M. Krstic, I.
Kanellakopoulos, P. Kokotovic, *Nonlinear and Adaptive Control Design*,
Wiley, 1995, "KKK" below: adaptive backstepping and parameter projection):
the plant's mass, a constant vertical force and a constant body torque per
attitude channel.  Its five states are

* ``mass_error`` ``rho_hat - 1``: the mass estimate ``m_hat = rho_hat m0``
  as a relative error of the mass ``m0`` the law believes (0 at the start,
  as every state: zero is the law as designed);
* ``force_z`` ``f_hat`` [N]: an inertial-frame vertical force;
* ``torque_x, torque_y, torque_z`` ``tau_hat`` [N m]: body torques.

**Parameterisation.**  The altitude channel's momentum balance is *linear*
in both unknowns, ``m z'' = n0(x) + c(x) U1 + m a0 + f_z`` (``c = cos phi
cos theta``, ``a0 = -g``, ``n0`` the drag; all three taken from the model
by evaluating ``mu z''`` at two masses ``mu``, its affinity checked), and the
inverse of the input gain ``c / m`` is the mass itself.  Estimating the
mass, the inverse ``1/b`` of the unknown high-frequency gain ``b = c/m``
(whose sign is known), rather than ``1/m`` is KKK's treatment of an unknown
control coefficient: the command stays linear in the estimates, with no
division by an estimate that could approach zero, and the bounds are
fractions of a mass.  (Estimating ``1/m`` would make ``z''`` linear in the
unknown, but ``U1 = (...) / (c theta_hat)`` then divides by the estimate,
and a force ``f_z`` would enter as the product ``f_z / m``.)  The unknown
but positive ``1/m`` weights the estimation errors in ``V`` (below); the
adaptation law never needs it.

**The law.**  With the backstepping errors of each channel (roll, pitch,
yaw, altitude) ``z1 = y_d - y``, ``z2 = v1 - y'``, ``v1 = y_d' + a1 z1`` and the
acceleration asked for ``v = z1 + a2 z2 + v1'`` (as
:class:`~quadctl.Backstepping`), the wrench solves
``F(x, p_hat) + G(x, p_hat) w + D(x, p_hat) d_hat = v`` for the design
parameters with ``mass = m_hat`` (:meth:`DerivedLaw.solve_wrench`), where
``D = dy''/d(f_z, tau)`` (``ca.jacobian`` of the model) and ``d_hat =
(f_hat, tau_hat)``: certainty equivalence.  On the plant (mass ``m``, force
``f``, torque ``tau``, ``m~ = m_hat - m``, ``f~ = f_hat - f``, ``tau~ =
tau_hat - tau``) the error dynamics are exactly

    ``z1' = -a1 z1 + z2``,
    ``z2' = -z1 - a2 z2 + D_att tau~`` (attitude),
    ``z2' = -z1 - a2 z2 - (m~ phi - f~) / m``, ``phi = v - a0`` (altitude).

**The adaptation.**  With

    ``V = sum_channels (z1^2 + z2^2)/2 + g^2 rho~^2 / (2 rho gamma_mass)
    + f~^2 / (2 m m0 gamma_force) + sum_i tau~_i^2 / (2 gamma_i J_ii^2)``

(``rho = m / m0``, ``J_ii`` the principal inertias the law believes), the
laws

    ``rho_hat' = (gamma_mass / g^2) phi z2_z``,
    ``f_hat' = -gamma_force m0 z2_z``,
    ``tau_hat' = -diag(gamma_i J_ii^2) D_att^T z2_att``

cancel every cross term and ``V' = -sum (a1 z1^2 + a2 z2^2) <= 0``
identically (:meth:`AdaptiveBackstepping.lyapunov_function` evaluates the
residual; the tests show it is round-off).  The scalings make every rate
``gamma`` a rate [1/s] at which a velocity error integrates into an
acceleration estimate (at hover ``phi = g``).  Tracking converges (Barbalat);
the estimates converge to the plant's values only on an exciting trajectory
(at hover the mass error and the vertical force are the same thing).

**Projection** (KKK 1995, Appendix E, the smooth projection, per coordinate
of a box).  Each estimate ``theta_hat`` has bounds ``[lo, hi]`` and a layer of
width ``eps = projection_layer (hi - lo)`` inside them.  An update ``tau``
pointing outward is scaled by ``1 - c``, ``c = (theta_hat - (hi - eps)) / eps``
(and likewise at ``lo``), zero at the bound: in continuous time the estimate
never leaves ``[lo, hi]``, and since the scaling only removes a term
``c theta~ tau >= 0`` (when the plant's value lies in the inner box
``[lo + eps, hi - eps]``), ``V' <= -sum (a1 z1^2 + a2 z2^2)`` still holds.
The bounds: ``mass_min <= rho_hat <= mass_max``, ``|f_hat| <= force_max m0 g``
and ``|tau_hat_i| <= torque_max l m0 g``.

Wrench level only: at the voltage level the last step would differentiate
the estimates' effect on the virtual wrench, i.e. the adaptation law itself
(KKK's tuning functions); not done here.

Integral sliding mode (:class:`IntegralSlidingMode`)
-----------------------------------------------------
The sliding surface of each channel carries the integral of the error,
``zeta' = e`` (one controller state per channel),

    ``s = e' + 2 lambda e + lambda^2 zeta``,

and the exponential reaching law ``s' = -k1 sw(s) - k2 s`` is imposed through
the affine split, ``w = G^-1 (y_d'' + 2 lambda e' + lambda^2 e + k1 sw(s) +
k2 s - F)``, so ``V = s^2/2`` has ``V' = -k1 s sw(s) - k2 s^2 <= 0``
identically.  On the surface the error obeys ``e'' + 2 lambda e' + lambda^2
e = 0`` (a double pole at ``-lambda``).  An unknown constant (a mass error,
a force) adds a constant ``Delta`` to ``s'``: the plain law
:class:`~quadctl.SlidingMode` with a boundary layer then settles at
``s = Delta / (k1/phi + k2)`` (within the layer) and ``e = s / c``, an
offset; here any
constant ``s`` is held by ``zeta`` alone, and the equilibrium has ``e =
zeta' = 0``: no steady-state offset, with a continuous (boundary-layer)
switching function.  This is why the integral surface was chosen over a
disturbance observer: one state per channel, the same reaching-law
analysis as the plain law, and no model of the disturbance (an observer
needs one of the disturbance's dynamics and adds two states per channel).
The surface is Slotine & Li's integral surface ``s = (d/dt + lambda)^2 int
e`` (J.-J. E. Slotine, W. Li, *Applied Nonlinear Control*, Prentice Hall,
1991, sec. 7.1); V. Utkin and J. Shi, "Integral sliding mode in systems
operating under uncertainty conditions", Proc. 35th IEEE CDC, 1996,
discuss integral sliding modes under uncertainty.  The default switching is the
boundary layer (``"saturation"``): with the integral the boundary layer
costs no accuracy, and it does not chatter.

Examples
--------
>>> import numpy as np
>>> ab = AdaptiveBackstepping()
>>> ab.state_names
('mass_error', 'force_z', 'torque_x', 'torque_y', 'torque_z')
>>> ab.initial_state(np.zeros(12), {}).tolist()
[0.0, 0.0, 0.0, 0.0, 0.0]
>>> IntegralSlidingMode().state_names
('int_e_phi', 'int_e_theta', 'int_e_psi', 'int_e_z')
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._validate import is_real
from ..channels import ANGLE_CHANNELS
from .backstepping import BacksteppingGains
from .base import REF_CHANNELS, ControlLaw, Gains, RefView, gain
from .derived import (LAW_CHANNELS, DerivedLaw, is_identically_zero, plant_flow,
                      reference_matrix, reference_row, time_derivative)

__all__ = ["AdaptiveBackstepping", "AdaptiveBacksteppingGains", "IntegralSlidingMode",
           "IntegralSMCGains", "project"]

_ALT = next(i for i, c in enumerate(LAW_CHANNELS) if c.name == "altitude")
_ATT = tuple(i for i, c in enumerate(LAW_CHANNELS) if c.is_angle)
_SWITCHING = ("sign", "saturation", "tanh")


def project(theta, rate, lo, hi, layer):
    """KKK's smooth projection of an update onto a box coordinate (module docstring).

    Parameters
    ----------
    theta : casadi.SX
        The estimate.
    rate : casadi.SX
        The unprojected update ``theta'``.
    lo, hi : casadi.SX or float
        The bounds the estimate never leaves.
    layer : casadi.SX or float
        Width of the layer inside the bounds where outward updates are
        scaled down (zero at the bound).

    Returns
    -------
    casadi.SX
        The projected update.

    Examples
    --------
    >>> t, r = ca.SX.sym("t"), ca.SX.sym("r")
    >>> f = ca.Function("p", [t, r], [project(t, r, 0.0, 1.0, 0.1)])
    >>> [round(float(f(t, r)), 12) for t, r in ((0.5, 2.0), (0.95, 2.0), (1.0, 2.0), (1.0, -2.0))]
    [2.0, 1.0, 0.0, -2.0]
    """
    c_hi = ca.fmax(0, (theta - (hi - layer)) / layer) * (rate > 0)
    c_lo = ca.fmax(0, ((lo + layer) - theta) / layer) * (rate < 0)
    return rate * (1 - c_hi - c_lo)


def _with_mass(p, mass, i_mass):
    """The parameter vector ``p`` with its mass entry replaced (by concatenation)."""
    return ca.vertcat(*[mass if i == i_mass else p[i] for i in range(p.shape[0])])


def _momentum(model, x, W, p, mu, i_mass):
    """``mu z''`` of the model with the mass ``mu`` (no disturbance)."""
    return mu * model.translational_acceleration(x, W, _with_mass(p, mu, i_mass))[0]


def _mass_regressor(model, x, p, i_mass):
    """``a0`` of ``m z'' = n0 + c U1 + m a0`` (gravity: ``-g``), checked affine in the mass.

    The checks run on fresh symbols (``p`` may be numbers, as in code
    generation); ``a0 = M(2) - M(1)`` is exact for an affine ``M(mu) = mu z''``.
    """
    xs, ps, W = ca.SX.sym("x", model.nx), ca.SX.sym("p", model.np), ca.SX.sym("U", 4)
    M = [_momentum(model, xs, W, ps, mu, i_mass) for mu in (1.0, 2.0, 3.0)]
    if not is_identically_zero(M[2] - 2 * M[1] + M[0], [xs, ps, W], model):
        raise ValueError("the altitude channel's m z'' is not affine in the mass in this "
                         "model: AdaptiveBackstepping needs m z'' = n0 + c U1 + m a0 + f")
    if not is_identically_zero(ca.jacobian(M[1] - M[0], W), [xs, ps, W], model):
        raise ValueError("the mass-proportional part of m z'' depends on the thrust in this "
                         "model: AdaptiveBackstepping cannot estimate the mass linearly")
    a0 = _momentum(model, x, W, p, 2.0, i_mass) - _momentum(model, x, W, p, 1.0, i_mass)
    return ca.substitute(a0, W, ca.SX.zeros(4))


def _switch(kind, s, width):
    if kind == "sign":
        return ca.sign(s)
    if kind == "saturation":
        return ca.fmin(ca.fmax(s / width, -1.0), 1.0)
    return ca.tanh(s / width)


class _StatefulDerivedLaw(DerivedLaw):
    """A derived law with controller states: :meth:`derive` takes ``xc`` and
    returns ``parts["xc_dot"]``."""

    def _xc_symbols(self):
        cache = self.__dict__.setdefault("_xcsym_cache", {})
        if "xc" not in cache:
            cache["xc"] = ca.vertcat(*[ca.SX.sym(n) for n in self.state_names])
        return cache["xc"]

    def law(self, model, x, xc, ref, k, pc) -> ControlLaw:
        """The symbolic law and the controller-state derivative (see :meth:`Controller.law`).

        Parameters
        ----------
        model : QuadrotorModel
        x, xc : casadi.SX
        ref : RefView
        k, pc : casadi.SX

        Returns
        -------
        ControlLaw
        """
        dm = self.design_model(model)
        R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        cmd, parts = self.derive(dm, x, R, k, pc, xc=xc)
        sig = self.law_signals(parts)
        out = ca.substitute([cmd, parts["xc_dot"]] + list(sig.values()), [R],
                            [reference_matrix(ref)])
        return ControlLaw(out[0], out[1], dict(zip(sig, out[2:])))

    def function(self, *, omega_r: str = "measured", model=None) -> ca.Function:
        """The derived command and state derivative as a named CasADi Function.

        Parameters
        ----------
        omega_r : {"measured", "closed"}
            As :meth:`DerivedLaw.named`.
        model : QuadrotorModel, optional

        Returns
        -------
        casadi.Function
            ``f(x, xc, R, k, p, Omega_r) -> (U, xc_dot)``.
        """
        dm, S, cmd, parts = self.named(model, omega_r)
        xc = self._xc_symbols()
        return ca.Function(self.function_name,
                           [S["x"], xc, S["R"], S["k"], S["p"], S["Omega_r"]],
                           [cmd, parts["xc_dot"]], ["x", "xc", "R", "k", "p", "Omega_r"],
                           ["U", "xc_dot"])

    def evaluate(self, names, x, ref=None, *, params=None, controller_params=None,
                 model=None) -> dict:
        """Not available for a law with controller states: use :meth:`function` or
        the simulation's signals.

        Parameters
        ----------
        names, x, ref, params, controller_params, model
            As :meth:`DerivedLaw.evaluate`.

        Returns
        -------
        dict
        """
        raise TypeError(f"{type(self).__name__} has controller states {self.state_names}; "
                        f"evaluate it with function() (inputs x, xc, R, k, p, Omega_r)")

    def lyapunov(self, x, ref=None, *, params=None, controller_params=None,
                 model=None):
        """Not available for a law with controller states: see :meth:`lyapunov_function`.

        Parameters
        ----------
        x, ref, params, controller_params, model
            As :meth:`DerivedLaw.lyapunov`.

        Returns
        -------
        LyapunovTrace
        """
        raise TypeError(f"{type(self).__name__}'s Lyapunov function involves its controller "
                        f"states and the plant's unknowns: use lyapunov_function()")

    def _closed_loop_symbols(self, dm):
        x = ca.SX.sym("x", dm.nx)
        xc = ca.SX.sym("xc", self.n_states)
        R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        k = ca.SX.sym("k", len(self.gains_type.names()))
        pc = ca.SX.sym("pc", dm.np)
        omega = ca.SX.sym("Omega", 4)
        return x, xc, R, k, pc, omega

    @staticmethod
    def _along(V, x, xdot, xc, xcdot, R):
        return time_derivative(V, x, xdot, R) + ca.jtimes(V, xc, xcdot)


# =============================================================================
# adaptive backstepping
# =============================================================================
@dataclass(frozen=True)
class AdaptiveBacksteppingGains(BacksteppingGains):
    """Backstepping's ``A1..A4`` (:class:`~quadctl.BacksteppingGains`, Table 5.10)
    and the adaptation rates and bounds of :class:`AdaptiveBackstepping`.

    ``a5_*`` belong to the voltage level and are not used (this law is
    wrench-level); they are kept so Backstepping's gains carry over.

    Attributes
    ----------
    a1_phi, a1_theta, a2_phi, a2_theta, a3_psi, a3_z, a4_psi, a4_z : float
        Backstepping's ``A1..A4`` [1/s], as :class:`~quadctl.BacksteppingGains`
        (Table 5.10).
    a5_1, a5_2, a5_3, a5_4 : float
        Unused (the voltage level's ``A5``).
    gamma_mass : float
        Mass adaptation rate [1/s] (``rho_hat' = (gamma_mass / g^2) phi z2_z``).
        Default 4.
    gamma_force : float
        Vertical-force adaptation rate [1/s] (``f_hat' = -gamma_force m0 z2_z``).
        Default 0.25: at hover a mass error and a vertical force are the same
        thing, and the two estimates share it in the ratio of their rates; the
        mass, the usual unknown, takes most.
    gamma_roll, gamma_pitch, gamma_yaw : float
        Torque adaptation rates [1/s] (``tau_hat' = -diag(gamma J^2) D^T z2``).
        Default 1.
    mass_min, mass_max : float
        Bounds of the mass estimate as fractions of the mass the law
        believes.  Default 0.5, 1.5.
    force_max : float
        Bound of ``|f_hat|`` as a fraction of the weight the law believes,
        ``m0 g``.  Default 0.3.
    torque_max : float
        Bound of each ``|tau_hat_i|`` as a fraction of ``l m0 g``.  Default 0.1.
    projection_layer : float
        Width of the projection layer inside each pair of bounds, as a
        fraction of the range, in ``(0, 0.5)``.  Default 0.1.

    Raises
    ------
    ValueError
        For a negative rate, ``mass_min`` not in ``(0, 1)``, ``mass_max``
        not above 1, a non-positive bound or a layer outside ``(0, 0.5)``;
        the message names the field.

    Examples
    --------
    >>> g = AdaptiveBacksteppingGains()
    >>> g.a4_z, g.gamma_mass, g.mass_max
    (5.0, 4.0, 1.5)
    >>> AdaptiveBacksteppingGains.preset("table_5_10").gamma_force
    0.25
    """

    gamma_mass: float = gain(4.0, "mass adaptation rate [1/s]")
    gamma_force: float = gain(0.25, "vertical-force adaptation rate [1/s]")
    gamma_roll: float = gain(1.0, "roll-torque adaptation rate [1/s]")
    gamma_pitch: float = gain(1.0, "pitch-torque adaptation rate [1/s]")
    gamma_yaw: float = gain(1.0, "yaw-torque adaptation rate [1/s]")
    mass_min: float = gain(0.5, "lower bound of the mass estimate [fraction of m0]")
    mass_max: float = gain(1.5, "upper bound of the mass estimate [fraction of m0]")
    force_max: float = gain(0.3, "bound of the vertical force estimate [fraction of m0 g]")
    torque_max: float = gain(0.1, "bound of each torque estimate [fraction of l m0 g]")
    projection_layer: float = gain(0.1, "projection layer [fraction of each range]")

    def __post_init__(self):
        super().__post_init__()
        name = type(self).__name__
        for f in ("gamma_mass", "gamma_force", "gamma_roll", "gamma_pitch", "gamma_yaw"):
            if getattr(self, f) < 0:
                raise ValueError(f"{name}.{f} must be >= 0, got {getattr(self, f)!r}")
        if not 0 < self.mass_min < 1:
            raise ValueError(f"{name}.mass_min must be in (0, 1) (a fraction of the mass the "
                             f"law believes, which starts the estimate), got {self.mass_min!r}")
        if not self.mass_max > 1:
            raise ValueError(f"{name}.mass_max must be > 1 (a fraction of the mass the law "
                             f"believes), got {self.mass_max!r}")
        for f in ("force_max", "torque_max"):
            if getattr(self, f) <= 0:
                raise ValueError(f"{name}.{f} must be > 0, got {getattr(self, f)!r}")
        if not 0 < self.projection_layer < 0.5:
            raise ValueError(f"{name}.projection_layer must be in (0, 0.5), got "
                             f"{self.projection_layer!r}")


class AdaptiveBackstepping(_StatefulDerivedLaw):
    r"""Adaptive backstepping of roll, pitch, yaw and altitude (wrench level).

    Backstepping (:class:`~quadctl.Backstepping`, ``level="wrench"``) with
    projected Lyapunov-based estimates of the mass, a vertical force and
    three body torques: see :mod:`quadctl.controllers.adaptive` for the
    derivation, ``V`` and the projection (Krstic, Kanellakopoulos &
    Kokotovic 1995).

    .. math::

       \dot{\hat\rho} = \mathrm{Proj}\Big(\frac{\gamma_m}{g^2}(v_z + g) z_{2,z}\Big),\quad
       \dot{\hat f} = \mathrm{Proj}(-\gamma_f m_0 z_{2,z}),\quad
       \dot{\hat\tau} = \mathrm{Proj}(-\Gamma D^T z_{2,att}),

    and :math:`\dot V = -\sum (a_1 z_1^2 + a_2 z_2^2)` identically (without
    active projection; at most that with it).

    Parameters
    ----------
    model : QuadrotorModel, optional
        The design model (its structure; wrench actuation).  ``None``: the
        model the law is simulated with.
    gains : AdaptiveBacksteppingGains or dict, optional
        Default: Table 5.10's ``A1..A4`` and the adaptation defaults.
    omega_r_iterations : int
        Fixed-point iterations closing the gyroscopic term.
    tilt_guard : float
        Lower bound on ``cos(phi) cos(theta)`` in the altitude input gain.
    saturation : {None, "priority"}
        As :class:`~quadctl.controllers.derived.DerivedLaw`.

    Attributes
    ----------
    state_names : tuple of str
        ``mass_error, force_z, torque_x, torque_y, torque_z``: ``m_hat / m0 - 1``,
        ``f_hat`` [N], ``tau_hat`` [N m].

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.thesis import thesis_model
    >>> m = thesis_model()
    >>> sc = qc.Scenario.tilt(0, t_final=20.0, params=m.params.replace(mass=0.55))
    >>> r = qc.simulate(m, AdaptiveBackstepping(), sc)     # the law believes 0.65 kg
    >>> round(float(r["z"][-1]), 3), bool(r["mass_error"][-1] < 0)
    (4.0, True)
    """

    gains_type = AdaptiveBacksteppingGains
    output = "wrench"
    state_names = ("mass_error", "force_z", "torque_x", "torque_y", "torque_z")
    function_name = "adaptive_backstepping"

    def __init__(self, model=None, gains=None, *, omega_r_iterations: int = 2,
                 tilt_guard: float = 0.2, saturation=None):
        super().__init__(model, gains, omega_r_iterations=omega_r_iterations,
                         tilt_guard=tilt_guard, saturation=saturation)
        if self.model is not None and self.model.actuation != "wrench":
            raise ValueError("AdaptiveBackstepping is a wrench-level law: its design model needs "
                             f"actuation='wrench', got actuation={self.model.actuation!r}")

    def initial_state(self, x0, ref0) -> np.ndarray:
        """The estimates at the start: the believed mass, no force, no torque.

        Parameters
        ----------
        x0 : numpy.ndarray
        ref0 : dict

        Returns
        -------
        numpy.ndarray
            Zeros.
        """
        return np.zeros(self.n_states)

    def derive(self, model, x, R, k, p, omega_r=None, *, xc=None):
        """The adaptive law (module docstring): command, adaptation, parts.

        Parameters
        ----------
        model : QuadrotorModel
        x, R, k, p : casadi.SX
            As :meth:`DerivedLaw.derive`.
        omega_r : casadi.SX, optional
            ``Omega_r`` to use instead of the fixed point.
        xc : casadi.SX, optional
            The estimates ``(rho_hat - 1, f_hat, tau_hat)``; default named symbols.

        Returns
        -------
        cmd : casadi.SX
            The wrench ``U1..U4``.
        parts : dict
            ``z13, z24`` (channel order), ``z1..z4`` (Backstepping's pairs),
            ``v``, ``phi`` (the mass regressor), ``rates`` (unprojected
            updates), ``xc_dot``, ``m_hat``, ``D`` and the split.
        """
        dm = model
        if dm.actuation != "wrench":
            raise ValueError("AdaptiveBackstepping is a wrench-level law: it needs a model with "
                             f"actuation='wrench', got actuation={dm.actuation!r}")
        xc = self._xc_symbols() if xc is None else xc
        K = self.gains_type.symbols(k)
        P = dm.param_dict(p)
        m0, g0, l0 = P["mass"], P["g"], P["arm_length"]
        i_mass = list(dm.param_names).index("mass")
        chans = self.law_channels
        A1 = ca.vertcat(K["a1_phi"], K["a1_theta"], K["a3_psi"], K["a3_z"])
        A2 = ca.vertcat(K["a2_phi"], K["a2_theta"], K["a4_psi"], K["a4_z"])
        rho, f_hat, tau_hat = 1 + xc[0], xc[1], xc[2:5]
        m_hat = rho * m0
        p_hat = _with_mass(p, m_hat, i_mass)
        # steps 1-2 (as Backstepping): errors and the acceleration asked for
        xdot = plant_flow(dm, x, ca.SX.sym("u", 4), p, "wrench")
        y = ca.vertcat(*[x[c.index] for c in chans])
        dy = ca.vertcat(*[x[c.rate_index] for c in chans])
        rows = [reference_row(c) for c in chans]
        r = [ca.vertcat(*[R[i, o] for i in rows]) for o in range(RefView.ORDERS)]
        z13 = r[0] - y
        v13 = r[1] + A1 * z13
        v13_dot = time_derivative(v13, x, xdot, R)
        z24 = v13 - dy
        v = z13 + A2 * z24 + v13_dot
        # what the disturbances do to the channel accelerations: D = dy''/d(fz, tau)
        W, Or, fz, tq = ca.SX.sym("U", 4), ca.SX.sym("Or"), ca.SX.sym("fz"), ca.SX.sym("tq", 3)
        rot = dm.rotational_acceleration(x, W, Or, p_hat, torque=tq)
        tr = dm.translational_acceleration(x, W, p_hat, force=ca.vertcat(0, 0, fz))
        # rows: the law's attitude channels; rot is in ANGLE_CHANNELS order
        D_att = ca.jacobian(ca.vertcat(*[rot[ANGLE_CHANNELS.index(LAW_CHANNELS[i].name)]
                                         for i in _ATT]), tq)
        D_z = ca.jacobian(tr[0], fz)
        # affine in the disturbance: D depends on neither the wrench nor Omega_r
        D_att, D_z = ca.substitute([D_att, D_z], [W, Or], [ca.SX.zeros(4), ca.SX(0)])
        delta = [None] * len(chans)
        d_att = ca.mtimes(D_att, tau_hat)
        for j, i in enumerate(_ATT):
            delta[i] = d_att[j]
        delta[_ALT] = D_z * f_hat
        # the gravity term a0 of m z'' = n0 + c U1 + m a0 + f (affine in the mass: checked)
        a0 = _mass_regressor(dm, x, p, i_mass)
        # certainty equivalence: the design parameters with m_hat, the estimates compensated
        split = self.affine_split(dm, x, p_hat)
        U, parts = self.solve_wrench(dm, x, p_hat, v - ca.vertcat(*delta), omega_r,
                                     split=split)
        # the adaptation (module docstring) and its projection
        phi = v[_ALT] - a0
        J = ca.vertcat(P["Ixx"], P["Iyy"], P["Izz"])
        gam = ca.vertcat(K["gamma_roll"], K["gamma_pitch"], K["gamma_yaw"])
        z2_att = ca.vertcat(*[z24[i] for i in _ATT])
        rates = ca.vertcat(K["gamma_mass"] / g0**2 * phi * z24[_ALT],
                           -K["gamma_force"] * m0 * z24[_ALT],
                           -(gam * J**2) * ca.mtimes(D_att.T, z2_att))
        weight, torque = m0 * g0, l0 * m0 * g0
        lo = ca.vertcat(K["mass_min"] - 1, -K["force_max"] * weight,
                        *([-K["torque_max"] * torque] * 3))
        hi = ca.vertcat(K["mass_max"] - 1, K["force_max"] * weight,
                        *([K["torque_max"] * torque] * 3))
        eps = K["projection_layer"] * (hi - lo)
        xc_dot = ca.vertcat(*[project(xc[i], rates[i], lo[i], hi[i], eps[i]) for i in range(5)])
        parts.update({"z13": z13, "z24": z24, "z1": z13[0:2], "z2": z24[0:2], "z3": z13[2:4],
                      "z4": z24[2:4], "v1": v13[0:2], "v3": v13[2:4], "v": v, "phi": phi,
                      "a0": a0, "rates": rates, "xc_dot": xc_dot, "m_hat": m_hat,
                      "D_att": D_att, "D_z": D_z, "lo": lo, "hi": hi, "eps": eps, "xc": xc,
                      "wstar": ca.vertcat(*[U[c.input_index] for c in chans])})
        return U, parts

    def law_signals(self, parts) -> dict:
        """Signals ``z1..z4`` (Backstepping's pairs) and ``m_hat`` [kg].

        Parameters
        ----------
        parts : dict

        Returns
        -------
        dict
        """
        return {"z1": parts["z1"], "z2": parts["z2"], "z3": parts["z3"], "z4": parts["z4"],
                "m_hat": parts["m_hat"]}

    def lyapunov_terms(self, parts) -> dict:
        """The tracking part of ``V``: ``0.5 |z_i|^2`` for ``z1..z4``.

        Parameters
        ----------
        parts : dict

        Returns
        -------
        dict
        """
        return {n: 0.5 * ca.sumsqr(parts[n]) for n in ("z1", "z2", "z3", "z4")}

    def lyapunov_function(self, model=None) -> ca.Function:
        """``V``, ``V'`` along the plant and the bound ``-sum (a1 z1^2 + a2 z2^2)``.

        The plant is the design model with the mass ``m`` and the constant
        disturbance ``d = (f_z, tau_x, tau_y, tau_z)`` (the model's inputs
        ``fz, tx, ty, tz``) unknown to the law; the rotor speeds ``Omega``
        are given (so the gyroscopic term is the plant's), as are the
        estimates ``xc``.  ``V' - bound`` is zero (round-off) where no
        projection acts and at most zero where one does (module docstring).

        Parameters
        ----------
        model : QuadrotorModel, optional
            Design model (default: the law's, else Table 3.1).

        Returns
        -------
        casadi.Function
            ``f(x, xc, R, k, pc, m, d, Omega) -> (V, dV, bound)``.

        Examples
        --------
        >>> import numpy as np
        >>> from quadctl.thesis import thesis_model
        >>> ab = AdaptiveBackstepping(thesis_model())
        >>> f = ab.lyapunov_function()
        >>> m = ab.design_model()
        >>> R = np.zeros((6, 5)); R[3, 0] = 4.0
        >>> x = m.hover_state(3.0); x[[0, 1, 7]] = [0.1, -0.2, 0.3]
        >>> V, dV, bound = (float(v) for v in f(x, [-0.1, 0.1, 0, 0, 0], R,
        ...     ab.gains.to_vector(), m.params.to_vector(), 0.55, [0.2, 0, 0, 0], np.full(4, 200)))
        >>> abs(dV - bound) < 1e-10, bound < 0
        (True, True)
        """
        dm = self.design_model(model)
        x, xc, R, k, pc, omega = self._closed_loop_symbols(dm)
        m, d = ca.SX.sym("m"), ca.SX.sym("d", 4)
        U, parts = self.derive(dm, x, R, k, pc, dm.omega_r(omega), xc=xc)
        P = dm.param_dict(pc)
        K = self.gains_type.symbols(k)
        p_plant = _with_mass(pc, m, list(dm.param_names).index("mass"))
        xdot = dm.dynamics(x, U, omega, p_plant, ca.vertcat(0, 0, d[0], d[1], d[2], d[3]))
        m0, g0 = P["mass"], P["g"]
        rho = m / m0
        J = ca.vertcat(P["Ixx"], P["Iyy"], P["Izz"])
        gam = ca.vertcat(K["gamma_roll"], K["gamma_pitch"], K["gamma_yaw"])
        z13, z24 = parts["z13"], parts["z24"]
        tt = xc[2:5] - d[1:4]
        V = (0.5 * ca.sumsqr(z13) + 0.5 * ca.sumsqr(z24)
             + g0**2 * (1 + xc[0] - rho) ** 2 / (2 * rho * K["gamma_mass"])
             + (xc[1] - d[0]) ** 2 / (2 * m * m0 * K["gamma_force"])
             + ca.sum1(tt**2 / (2 * gam * J**2)))
        A1 = ca.vertcat(K["a1_phi"], K["a1_theta"], K["a3_psi"], K["a3_z"])
        A2 = ca.vertcat(K["a2_phi"], K["a2_theta"], K["a4_psi"], K["a4_z"])
        bound = -ca.sum1(A1 * z13**2) - ca.sum1(A2 * z24**2)
        dV = self._along(V, x, xdot, xc, parts["xc_dot"], R)
        return ca.Function("adaptive_backstepping_lyapunov",
                           [x, xc, R, k, pc, m, d, omega], [V, dV, bound],
                           ["x", "xc", "R", "k", "pc", "m", "d", "Omega"], ["V", "dV", "bound"])

    def describe(self, model=None) -> str:
        """Readable text of the derived law and of its adaptation laws.

        Parameters
        ----------
        model : QuadrotorModel, optional

        Returns
        -------
        str

        Examples
        --------
        >>> print(AdaptiveBackstepping().describe().splitlines()[-1])
          torque_z' = Proj(...)
        """
        _, _, _, parts = self.named(model)
        lines = [super().describe(model), "",
                 "adaptation, each update projected onto its bounds (KKK 1995, Appendix E):"]
        for n, r in zip(self.state_names, ca.vertsplit(parts["rates"])):
            text = str(ca.simplify(r))
            lines.append(f"  {n}' = Proj({text if len(text) < 400 else '...'})")
        return "\n".join(lines)

    def _describe_title(self):
        return "Adaptive backstepping (wrench level)"

    def _describe_notes(self):
        return ["estimates m_hat/m0 - 1, f_hat [N], tau_hat [N m] (projected onto their "
                "bounds)"]

    def __repr__(self):
        g = ", ".join(f"{k}={v:g}" for k, v in self.gains.to_dict().items())
        return f"AdaptiveBackstepping({g})"


# =============================================================================
# integral sliding mode
# =============================================================================
@dataclass(frozen=True)
class IntegralSMCGains(Gains):
    """Integral sliding surfaces and reaching laws of :class:`IntegralSlidingMode`.

    Each channel has ``s = e' + 2 lambda e + lambda^2 int e`` and the
    reaching law ``s' = -k1 sw(s) - k2 s``; the gains act on accelerations,
    as :class:`~quadctl.SMCGains`'.

    Attributes
    ----------
    roll_lambda, pitch_lambda, yaw_lambda : float
        Double pole ``-lambda`` of the sliding dynamics [1/s].  Default 2.
    altitude_lambda : float
        Default 1 [1/s].
    roll_k1, pitch_k1, yaw_k1 : float
        Switching gains [rad/s^2].  Default 0.5.
    altitude_k1 : float
        Switching gain [m/s^2].  Default 1.
    roll_k2, pitch_k2, yaw_k2, altitude_k2 : float
        Proportional reaching gains [1/s].  Default 4.

    Raises
    ------
    ValueError
        For a ``lambda`` that is not positive or a negative ``k1``, ``k2``.

    Examples
    --------
    >>> IntegralSMCGains().altitude_lambda
    1.0
    """

    roll_lambda: float = gain(2.0, "roll sliding pole [1/s]")
    roll_k1: float = gain(0.5, "roll switching gain [rad/s^2]")
    roll_k2: float = gain(4.0, "roll proportional reaching gain [1/s]")
    pitch_lambda: float = gain(2.0, "pitch sliding pole [1/s]")
    pitch_k1: float = gain(0.5, "pitch switching gain [rad/s^2]")
    pitch_k2: float = gain(4.0, "pitch proportional reaching gain [1/s]")
    yaw_lambda: float = gain(2.0, "yaw sliding pole [1/s]")
    yaw_k1: float = gain(0.5, "yaw switching gain [rad/s^2]")
    yaw_k2: float = gain(4.0, "yaw proportional reaching gain [1/s]")
    altitude_lambda: float = gain(1.0, "altitude sliding pole [1/s]")
    altitude_k1: float = gain(1.0, "altitude switching gain [m/s^2]")
    altitude_k2: float = gain(4.0, "altitude proportional reaching gain [1/s]")

    def __post_init__(self):
        super().__post_init__()
        for f in self.names():
            v = getattr(self, f)
            if f.endswith("_lambda") and not v > 0:
                raise ValueError(f"{type(self).__name__}.{f} must be > 0, got {v!r}")
            if not f.endswith("_lambda") and v < 0:
                raise ValueError(f"{type(self).__name__}.{f} must be >= 0, got {v!r}")


class IntegralSlidingMode(_StatefulDerivedLaw):
    r"""Sliding mode with an integral sliding surface (module docstring).

    .. math::

       s = \dot e + 2\lambda e + \lambda^2 \int e, \qquad
       w = G^{-1}\big(\ddot y_d + 2\lambda\dot e + \lambda^2 e + k_1 \mathrm{sw}(s)
       + k_2 s - F\big),

    so :math:`\dot s = -k_1 \mathrm{sw}(s) - k_2 s` and ``V = s^2/2``
    decreases; a constant unknown (mass error, force) leaves no
    steady-state error (Utkin & Shi 1996; Slotine & Li 1991, sec. 7.1).

    Parameters
    ----------
    model : QuadrotorModel, optional
        The design model (its structure).  ``None``: the simulated model.
    gains : IntegralSMCGains or dict, optional
    switching : {"saturation", "sign", "tanh"}
        ``sw(s)``; default the boundary layer ``sat(s / boundary_layer)``.
    boundary_layer : float
        Width of the boundary layer in units of ``s`` (rad/s, m/s).  Default 0.05.
    omega_r_iterations : int
        Fixed-point iterations closing the gyroscopic term at the wrench level.
    tilt_guard : float
        Lower bound on ``cos(phi) cos(theta)`` in the altitude input gain.
    saturation : {None, "priority"}
        As :class:`~quadctl.controllers.derived.DerivedLaw`.

    Attributes
    ----------
    state_names : tuple of str
        ``int_e_phi, int_e_theta, int_e_psi, int_e_z``: the integrated errors.

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.thesis import thesis_model
    >>> m = thesis_model()
    >>> sc = qc.Scenario.tilt(15, t_final=15.0, params=m.params.replace(mass=0.55))
    >>> r = qc.simulate(m, IntegralSlidingMode(), sc)
    >>> abs(float(r["z"][-1]) - 4.0) < 1e-4
    True
    """

    gains_type = IntegralSMCGains
    output = "wrench"
    function_name = "integral_smc_wrench"

    def __init__(self, model=None, gains=None, *, switching: str = "saturation",
                 boundary_layer: float = 0.05, omega_r_iterations: int = 2,
                 tilt_guard: float = 0.2, saturation=None):
        super().__init__(model, gains, omega_r_iterations=omega_r_iterations,
                         tilt_guard=tilt_guard, saturation=saturation)
        if switching not in _SWITCHING:
            raise ValueError(f"switching must be one of {_SWITCHING}, got {switching!r}")
        if not is_real(boundary_layer) or not (math.isfinite(boundary_layer)
                                               and boundary_layer > 0):
            raise ValueError(f"boundary_layer must be a positive float, got {boundary_layer!r}")
        self.switching = switching
        self.boundary_layer = float(boundary_layer)
        self.state_names = tuple(f"int_e_{c.state}" for c in self.law_channels)

    def derive(self, model, x, R, k, p, omega_r=None, *, xc=None):
        """The integral sliding-mode law and ``zeta' = e``.

        Parameters
        ----------
        model : QuadrotorModel
        x, R, k, p : casadi.SX
        omega_r : casadi.SX, optional
        xc : casadi.SX, optional
            The integrated errors; default named symbols.

        Returns
        -------
        U : casadi.SX
        parts : dict
            ``e``, ``de``, ``s``, ``v``, ``xc_dot`` and the split.
        """
        xc = self._xc_symbols() if xc is None else xc
        K = self.gains_type.symbols(k)
        e, de, s, v = [], [], [], []
        for i, c in enumerate(self.law_channels):
            lam, k1, k2 = (K[f"{c.name}_{n}"] for n in ("lambda", "k1", "k2"))
            ei, dei, ddr = self.tracking_error(x, R, c)
            si = dei + 2 * lam * ei + lam**2 * xc[i]
            vi = ddr + 2 * lam * dei + lam**2 * ei + k1 * self._sw(si) + k2 * si
            e.append(ei), de.append(dei), s.append(si), v.append(vi)
        U, parts = self.solve_wrench(model, x, p, ca.vertcat(*v), omega_r)
        e = ca.vertcat(*e)
        parts.update({"e": e, "de": ca.vertcat(*de), "s": ca.vertcat(*s), "xc_dot": e})
        return U, parts

    def _sw(self, s):
        return _switch(self.switching, s, self.boundary_layer)

    def law_signals(self, parts) -> dict:
        """Signals ``s_<channel>`` and ``e_<channel>``.

        Parameters
        ----------
        parts : dict

        Returns
        -------
        dict
        """
        sig = {f"s_{c.name}": parts["s"][i] for i, c in enumerate(self.law_channels)}
        sig.update(super().law_signals(parts))
        return sig

    def lyapunov_terms(self, parts) -> dict:
        """``V_i = s_i^2 / 2`` per channel.

        Parameters
        ----------
        parts : dict

        Returns
        -------
        dict
        """
        return {c.name: 0.5 * parts["s"][i] ** 2 for i, c in enumerate(self.law_channels)}

    def lyapunov_function(self, model=None) -> ca.Function:
        """``V = sum s^2/2``, ``V'`` along the plant and ``-sum (k1 s sw(s) + k2 s^2)``.

        The plant is the design model (the parameters the law believes)
        with the rotor speeds ``Omega`` given; ``xc' = e``.

        Parameters
        ----------
        model : QuadrotorModel, optional

        Returns
        -------
        casadi.Function
            ``f(x, xc, R, k, p, Omega) -> (V, dV, bound)``.

        Examples
        --------
        >>> import numpy as np
        >>> f = IntegralSlidingMode().lyapunov_function()
        >>> x = np.zeros(12); x[6], x[0] = 3.0, 0.2
        >>> R = np.zeros((6, 5)); R[3, 0] = 4.0
        >>> from quadctl import QuadrotorParams
        >>> V, dV, b = (float(v) for v in f(x, [0.1, 0, 0, -0.2], R,
        ...     IntegralSMCGains().to_vector(), QuadrotorParams().to_vector(), np.zeros(4)))
        >>> abs(dV - b) < 1e-9, b < 0
        (True, True)
        """
        dm = self.design_model(model)
        x, xc, R, k, pc, omega = self._closed_loop_symbols(dm)
        U, parts = self.derive(dm, x, R, k, pc, dm.omega_r(omega), xc=xc)
        xdot = dm.dynamics(x, U, omega, pc)
        K = self.gains_type.symbols(k)
        s = parts["s"]
        V = 0.5 * ca.sumsqr(s)
        bound = 0
        for i, c in enumerate(self.law_channels):
            bound = bound - K[f"{c.name}_k1"] * s[i] * self._sw(s[i]) - K[f"{c.name}_k2"] * s[i]**2
        dV = self._along(V, x, xdot, xc, parts["xc_dot"], R)
        return ca.Function("integral_smc_lyapunov", [x, xc, R, k, pc, omega], [V, dV, bound],
                           ["x", "xc", "R", "k", "pc", "Omega"], ["V", "dV", "bound"])

    def structure_key(self):
        """Everything that changes the law's structure: switching, boundary layer, options.

        Returns
        -------
        tuple
        """
        return super().structure_key() + (self.switching, self.boundary_layer)

    def _describe_title(self):
        return f"Integral sliding mode (switching = {self.switching})"

    def _describe_channel(self, channel):
        y = channel.state
        return [f"  e = {y}_d - {y},  s = e' + 2 lambda e + lambda^2 int e"]

    def __repr__(self):
        g = ", ".join(f"{k}={v:g}" for k, v in self.gains.to_dict().items())
        return f"IntegralSlidingMode(switching={self.switching!r}, {g})"
