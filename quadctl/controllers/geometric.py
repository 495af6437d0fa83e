r"""Geometric tracking control on SE(3), with a differential-flatness feedforward.

The law of Lee, Leok and McClamroch (2010), "Geometric tracking control of a
quadrotor UAV on SE(3)", 49th IEEE Conference on Decision and Control, in
the form of RotorPy 3.0's ``SE3Control`` (Folk et al. 2023), with the
feedforward of Mellinger and Kumar (2011), "Minimum snap trajectory
generation and control for quadrotors", ICRA.  It is a *position-level* law,
like :class:`~quadctl.controllers.position.PositionController`: it reads the
reference rows ``x, y, z`` (value and derivatives up to the snap) and
``psi`` (with its rate) and outputs the wrench ``(U1, U2, U3, U4)``.

With the position ``r = (x, y, z)`` (z up), the velocity ``v``, the rotation
``R`` of eq 3.1 (from the published Euler angles, so the law sees the
attitude of the quaternion the default model integrates, at any tilt) and
the body rates ``Omega = R_tau eta'`` (eq 3.2, :meth:`QuadrotorModel.body_rates
<quadctl.model.QuadrotorModel.body_rates>`), the mass ``m``, the inertia
tensor ``J`` (products of inertia included) and ``g`` that the controller
believes:

1. **Force.**  ``e_x = r - r_d``, ``e_v = v - r_d'`` and
   ``F_des = m (-K_x e_x - K_v e_v + r_d'' + g e3)`` (``K_x, K_v``
   diagonal, per axis).
2. **Thrust.**  ``U1 = F_des . R e3`` (the force projected on the body
   axis the rotors push along).
3. **Desired attitude.**  ``b3_d = F_des / |F_des|``, ``c1 = (cos psi_d,
   sin psi_d, 0)``, ``b2_d = (b3_d x c1) / |b3_d x c1|``, ``b1_d = b2_d x
   b3_d``, ``R_d = [b1_d, b2_d, b3_d]``.
4. **Errors on SO(3).**  ``e_R = vee(R_d^T R - R^T R_d) / 2`` (for a
   rotation by ``a`` about a unit axis ``n`` from ``R_d``, ``e_R = sin(a)
   n``), ``e_Omega = Omega - R^T omega_d`` with ``omega_d`` the desired
   angular velocity in the inertial frame (below).
5. **Moment.**  ``M = J (-K_R e_R - K_Omega e_Omega) + Omega x J Omega
   - J (Omega^ R^T omega_d - R^T alpha_d)`` (``K_R, K_Omega`` diagonal,
   per axis), then ``U2 = M_x / l``, ``U3 = M_y / l`` (the model's moments
   are ``(l U2, l U3, U4)``), ``U4 = M_z``.

The feedforward ``omega_d, alpha_d`` (option ``feedforward``):

``"flatness"`` (default)
    Mellinger and Kumar's flat map: the attitude ``R_f`` of step 3 for the
    reference alone, ``F_f = m (r_d'' + g e3)`` and ``psi_d``, is a function
    of the flat outputs, so its angular velocity ``Omega_f = vee(R_f^T R_f')``
    needs the reference's jerk and ``psi_d'`` (it is their ``h_omega``:
    ``Omega_f . b1 = -h . b2``, ``Omega_f . b2 = h . b1`` with ``h = m (r_d'''
    - (b3 . r_d''') b3) / |F_f|``) and its angular acceleration
    ``Omega_f'`` the snap and ``psi_d''``.  Both are exact time derivatives,
    taken symbolically in the reference columns (each column's derivative
    is the next one).  ``omega_d = R_f Omega_f`` and ``alpha_d = R_f
    Omega_f'`` (the inertial angular velocity and acceleration of ``R_f``):
    at zero tracking error ``R_f = R_d`` and this is Lee's ``R_d Omega_d``,
    ``R_d Omega_d'``.
``"rotorpy"``
    RotorPy 3.0's ``SE3Control`` command for command: ``e_Omega = Omega -
    (0, 0, psi_d')`` (the body-frame rate it calls "oversimplified") and no
    angular-acceleration terms: ``M = J (-K_R e_R - K_Omega e_Omega) + Omega x
    J Omega``.  With a reference of zero jerk, snap and yaw rate the two
    options give the same command.

The default gains are RotorPy 3.0's (``SE3Control``: ``kp_pos = (6.5, 6.5,
15)``, ``kd_pos = (4, 4, 9)``, ``kp_att = 310``, ``kd_att = 57``); the
attitude gains multiply ``J``, so they are in 1/s^2 and 1/s and carry over
to any airframe.  Like RotorPy's, the law does not compensate the model's
translational drag ``Kt``, rotational drag ``Kr`` nor the rotors' gyroscopic
term; the thrust ``U1`` goes negative when the vehicle points its rotors
down (a clipping allocation applies none of it; ``saturation="priority"``
hands on the attitude-priority wrench instead, which keeps the righting
moment: see the user guide).  It is singular where ``F_des = 0`` (a commanded free fall) or
``b3_d`` is parallel to ``c1``.

Examples
--------
>>> import numpy as np, quadctl as qc
>>> ctrl = qc.Geometric()
>>> ctrl.gains.kx_z, ctrl.gains.kR_x, ctrl.feedforward
(15.0, 310.0, 'flatness')
>>> m = qc.QuadrotorModel()
>>> f = ctrl.law_function(m, states=False)
>>> R = np.zeros((6, 5)); R[3, 0] = 1.0                 # hover at z = 1 m
>>> U = f(m.hover_state(z=1.0), R, ctrl.gains.to_vector(), m.params.to_vector())
>>> np.round(np.asarray(U).ravel(), 4).tolist()         # (m g, 0, 0, 0)
[6.3765, 0.0, 0.0, 0.0]
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._validate import is_real
from ..channels import channel as _channel
from ..model import rotation_matrix
from .base import REF_CHANNELS, ControlLaw, Controller, Gains, RefView, gain
from .derived import SATURATIONS, feasible_wrench, reference_matrix, reference_row

__all__ = [
    "FEEDFORWARDS",
    "Geometric",
    "GeometricGains",
    "attitude_error",
    "desired_attitude",
    "vee",
]

FEEDFORWARDS = ("flatness", "rotorpy")
"""The feedforward options of :class:`Geometric` (see the module docstring)."""

_AXES = tuple(_channel(n) for n in "xy") + (_channel("altitude"),)
"""Position channels in the order of the law's vectors: x, y, z."""
_YAW = _channel("yaw")
_TERMS = ("kx", "kv", "kR", "kOmega")
_DIMS = tuple(c.state for c in _AXES)
"""Axis suffixes of the gains: the position channels' states, x, y, z."""


@dataclass(frozen=True)
class GeometricGains(Gains):
    """Gains of :class:`Geometric`, per axis; defaults are RotorPy 3.0's ``SE3Control``.

    ``F_des = m (-K_x e_x - K_v e_v + r_d'' + g e3)`` and ``M = J (-K_R e_R
    - K_Omega e_Omega) + ...`` with diagonal ``K_x = diag(kx_x, kx_y,
    kx_z)`` and so on (module :mod:`quadctl.controllers.geometric`).  The
    position axes are inertial (x, y, z up), the attitude axes are body
    axes.  Every gain must be nonnegative (a ``ValueError`` names the field
    otherwise); the stability result of Lee et al. needs them positive.

    Attributes
    ----------
    kx_x, kx_y, kx_z : float
        Position error gains [1/s^2].  RotorPy's ``kp_pos``: 6.5, 6.5, 15.
    kv_x, kv_y, kv_z : float
        Velocity error gains [1/s].  RotorPy's ``kd_pos``: 4, 4, 9.
    kR_x, kR_y, kR_z : float
        Attitude error gains [1/s^2] (they multiply ``J``).  RotorPy's
        ``kp_att``: 310 on every axis.
    kOmega_x, kOmega_y, kOmega_z : float
        Body-rate error gains [1/s] (they multiply ``J``).  RotorPy's
        ``kd_att``: 57 on every axis.

    Examples
    --------
    >>> GeometricGains().kv_z, GeometricGains.names()[6]
    (9.0, 'kR_x')
    >>> GeometricGains.from_axes(kR=200.0).kR_y
    200.0
    >>> GeometricGains(kv_x=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: GeometricGains.kv_x must be nonnegative, got -1.0
    """

    kx_x: float = gain(6.5, "x position error gain [1/s^2]")
    kx_y: float = gain(6.5, "y position error gain [1/s^2]")
    kx_z: float = gain(15.0, "z position error gain [1/s^2]")
    kv_x: float = gain(4.0, "x velocity error gain [1/s]")
    kv_y: float = gain(4.0, "y velocity error gain [1/s]")
    kv_z: float = gain(9.0, "z velocity error gain [1/s]")
    kR_x: float = gain(310.0, "body x attitude error gain [1/s^2]")
    kR_y: float = gain(310.0, "body y attitude error gain [1/s^2]")
    kR_z: float = gain(310.0, "body z attitude error gain [1/s^2]")
    kOmega_x: float = gain(57.0, "body x rate error gain [1/s]")
    kOmega_y: float = gain(57.0, "body y rate error gain [1/s]")
    kOmega_z: float = gain(57.0, "body z rate error gain [1/s]")

    def __post_init__(self):
        super().__post_init__()
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v < 0:
                raise ValueError(f"{type(self).__name__}.{f.name} must be nonnegative, "
                                 f"got {v!r}")

    @classmethod
    def from_axes(cls, kx=None, kv=None, kR=None, kOmega=None) -> GeometricGains:
        """Gains from per-axis vectors (or one number for the three axes).

        Parameters
        ----------
        kx, kv, kR, kOmega : float or array_like of 3, optional
            ``K_x`` [1/s^2], ``K_v`` [1/s], ``K_R`` [1/s^2], ``K_Omega``
            [1/s] on the axes x, y, z; ``None`` keeps the defaults.

        Returns
        -------
        GeometricGains

        Raises
        ------
        ValueError
            For a vector that is not of 3 entries (naming the argument and
            its shape) or a negative or non-finite entry (naming the field).
        TypeError
            For a non-real entry.

        Examples
        --------
        >>> GeometricGains.from_axes(kx=(1, 2, 3)).kx_y
        2.0
        >>> GeometricGains.from_axes(kv=[1.0, 2.0])
        Traceback (most recent call last):
        ...
        ValueError: GeometricGains.from_axes: kv must be a number or 3 numbers (x, y, z), got shape (2,)
        """
        values = {}
        for term, given in zip(_TERMS, (kx, kv, kR, kOmega)):
            if given is None:
                continue
            if is_real(given):
                vec = [given] * 3
            else:
                arr = np.asarray(given, dtype=object)
                if arr.shape != (3,):
                    raise ValueError(f"{cls.__name__}.from_axes: {term} must be a number or 3 "
                                     f"numbers (x, y, z), got shape {arr.shape}")
                vec = list(arr)
            values.update({f"{term}_{d}": v for d, v in zip(_DIMS, vec)})
        return cls(**values)

    def axes(self, term: str) -> np.ndarray:
        """One gain's three axes as a vector.

        Parameters
        ----------
        term : {"kx", "kv", "kR", "kOmega"}

        Returns
        -------
        numpy.ndarray
            Shape (3,), axes x, y, z.

        Examples
        --------
        >>> GeometricGains().axes("kx").tolist()
        [6.5, 6.5, 15.0]
        """
        if term not in _TERMS:
            raise ValueError(f"term must be one of {_TERMS}, got {term!r}")
        return np.array([getattr(self, f"{term}_{d}") for d in _DIMS])


# -----------------------------------------------------------------------------
# SO(3) building blocks (CasADi)
# -----------------------------------------------------------------------------
def vee(S):
    """The vector ``s`` of a skew-symmetric 3 x 3 matrix ``S = s^`` (``S a = s x a``).

    Written as RotorPy's ``vee_map``: ``(-S[1, 2], S[0, 2], -S[0, 1])``.

    Parameters
    ----------
    S : casadi.SX
        Shape (3, 3).

    Returns
    -------
    casadi.SX
        Shape (3, 1).

    Examples
    --------
    >>> import casadi as ca
    >>> ca.evalf(vee(ca.skew(ca.DM([1.0, 2.0, 3.0])))).full().ravel().tolist()
    [1.0, 2.0, 3.0]
    """
    return ca.vertcat(-S[1, 2], S[0, 2], -S[0, 1])


def desired_attitude(F, psi):
    """``R_d = [b1_d, b2_d, b3_d]``: ``b3_d`` along ``F``, ``b1_d`` towards the yaw ``psi``.

    ``b3_d = F / |F|``, ``b2_d = (b3_d x c1) / |b3_d x c1|`` with ``c1 =
    (cos psi, sin psi, 0)``, ``b1_d = b2_d x b3_d`` (Lee et al. 2010, as
    RotorPy writes it).

    Parameters
    ----------
    F : casadi.SX
        The force asked for, inertial axes, shape (3,) [N] (any positive
        multiple gives the same ``R_d``).
    psi : casadi.SX
        Yaw reference [rad].

    Returns
    -------
    casadi.SX
        Shape (3, 3), body to inertial.

    Examples
    --------
    >>> import casadi as ca
    >>> Rd = desired_attitude(ca.DM([0.0, 0.0, 1.0]), 0.0)
    >>> ca.evalf(Rd).full().tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    F = ca.vec(ca.SX(F))
    b3 = F / ca.norm_2(F)
    c1 = ca.vertcat(ca.cos(psi), ca.sin(psi), 0)
    b2 = ca.cross(b3, c1)
    b2 = b2 / ca.norm_2(b2)
    b1 = ca.cross(b2, b3)
    return ca.horzcat(b1, b2, b3)


def attitude_error(R, Rd):
    """``e_R = vee(R_d^T R - R^T R_d) / 2``, the attitude error of Lee et al. (2010).

    Zero iff ``R = R_d`` (within ``180`` degrees); for ``R = R_d exp(a n^)``,
    ``e_R = sin(a) n``.

    Parameters
    ----------
    R, Rd : casadi.SX
        Actual and desired rotations, shape (3, 3).

    Returns
    -------
    casadi.SX
        Shape (3, 1), body axes.

    Examples
    --------
    >>> import math, numpy as np, casadi as ca
    >>> from quadctl.model import rotation_matrix
    >>> e = attitude_error(ca.DM(rotation_matrix(0.5, 0.0, 0.0)), ca.DM.eye(3))  # roll 0.5 rad
    >>> np.allclose(np.asarray(e).ravel(), [math.sin(0.5), 0.0, 0.0], atol=1e-15)
    True
    """
    return vee(0.5 * (ca.mtimes(Rd.T, R) - ca.mtimes(R.T, Rd)))


def _reference_derivative(expr, Rs):
    """Time derivative of ``expr(Rs)``, reference column ``o`` having derivative ``o + 1``."""
    last = Rs.shape[1] - 1
    if ca.depends_on(expr, Rs[:, last]):  # pragma: no cover - the structure forbids it
        raise ValueError("the feedforward would need reference derivatives beyond the snap")
    return ca.jtimes(expr, ca.vec(Rs[:, :last]), ca.vec(Rs[:, 1:]))


# -----------------------------------------------------------------------------
# the law
# -----------------------------------------------------------------------------
class Geometric(Controller):
    """Geometric tracking control on SE(3) (module :mod:`quadctl.controllers.geometric`).

    Parameters
    ----------
    gains : GeometricGains or dict, optional
        Default: RotorPy 3.0's ``SE3Control`` gains.
    feedforward : {"flatness", "rotorpy"}
        ``"flatness"`` (default): the desired angular velocity and
        acceleration of the flat map (the reference's jerk, snap and yaw
        rates), Mellinger and Kumar (2011).  ``"rotorpy"``: RotorPy 3.0's
        ``SE3Control`` command for command (desired body rate ``(0, 0,
        psi_d')``, no angular-acceleration feedforward).
    saturation : {None, "priority"}
        ``None`` (default): the wrench as derived (RotorPy's law).
        ``"priority"``: the wrench made feasible for the rotor limits the
        law believes, with attitude priority
        (:func:`~quadctl.controllers.derived.feasible_wrench`: the moment
        kept, the collective thrust moved into range), as the derived laws'
        option of the same name.  Upside down the law asks for a negative
        thrust with its righting moment; a clipping allocation then stops
        every rotor, while the feasible wrench keeps the moment (on the
        least thrust that allows it) and rights the vehicle.

    Attributes
    ----------
    feedforward : str
    state_names : tuple
        Empty: the law is static.

    Raises
    ------
    ValueError
        For an unknown ``feedforward`` or ``saturation``.

    Examples
    --------
    >>> import quadctl as qc
    >>> tr = qc.figure_eight(2.0, 1.0, 8.0)
    >>> r = qc.simulate(qc.QuadrotorModel(), qc.Geometric(), tr.scenario(t_final=4.0))
    >>> e = r.reference("x") - r["x"]
    >>> bool(abs(e).max() < 0.02), r.diverged
    (True, False)
    """

    gains_type = GeometricGains
    output = "wrench"

    def __init__(self, gains=None, *, feedforward: str = "flatness", saturation=None):
        if not isinstance(feedforward, str) or feedforward not in FEEDFORWARDS:
            raise ValueError(f"feedforward must be one of {FEEDFORWARDS}, got {feedforward!r}")
        if saturation not in SATURATIONS:
            raise ValueError(f"Geometric.saturation must be one of {SATURATIONS}, "
                             f"got {saturation!r}")
        super().__init__(gains)
        self.feedforward = feedforward
        self.saturation = saturation

    # -- the contract ---------------------------------------------------------------
    def law(self, model, x, xc, ref, k, pc) -> ControlLaw:
        """The law (see :meth:`Controller.law <quadctl.controllers.base.Controller.law>`).

        Parameters
        ----------
        model : QuadrotorModel
        x, xc : casadi.SX
            Plant state (the states of eq 3.25); no controller states.
        ref : RefView
        k, pc : casadi.SX
            Gains (:class:`GeometricGains` order) and believed parameters.

        Returns
        -------
        ControlLaw
            ``u = (U1, U2, U3, U4)``; signals ``F_des`` (3), ``R_des`` (9,
            column-major), ``e_R`` (3), ``e_Omega`` (3), ``omega_d`` and
            ``alpha_d`` (3 each, inertial axes), ``moment`` (3, body axes).
        """
        parts = self.derive(model, x, reference_matrix(ref), k, pc)
        signals = {n: parts[n] for n in ("F_des", "R_des", "e_R", "e_Omega", "omega_d",
                                         "alpha_d", "moment")}
        return ControlLaw(parts["u"], ca.SX(0, 1), signals)

    def feedforward_function(self, model) -> ca.Function:
        """``omega_d, alpha_d`` as functions of the reference matrix and the believed parameters.

        Parameters
        ----------
        model : QuadrotorModel

        Returns
        -------
        casadi.Function
            ``ff(R, pc) -> (omega_d, alpha_d)`` [rad/s, rad/s^2], inertial
            axes; zero for ``feedforward="rotorpy"`` (its rate is a body rate,
            see :meth:`derive`).
        """
        Rs = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        pc = ca.SX.sym("pc", model.np)
        if self.feedforward == "rotorpy":
            z = ca.SX.zeros(3)
            return ca.Function("qc_geometric_ff", [Rs, pc], [z, z], ["R", "pc"],
                               ["omega_d", "alpha_d"])
        P = model.param_dict(pc)
        rows = [reference_row(c) for c in _AXES]
        acc = ca.vertcat(*[Rs[i, 2] for i in rows])
        Ff = P["mass"] * (acc + ca.vertcat(0, 0, P["g"]))
        Rf = desired_attitude(Ff, Rs[reference_row(_YAW), 0])
        Rf_dot = ca.reshape(_reference_derivative(ca.vec(Rf), Rs), 3, 3)
        A = ca.mtimes(Rf.T, Rf_dot)                   # Omega_f^ (skew up to round-off)
        Omega_f = vee(0.5 * (A - A.T))
        Omega_f_dot = _reference_derivative(Omega_f, Rs)
        return ca.Function("qc_geometric_ff", [Rs, pc],
                           [ca.mtimes(Rf, Omega_f), ca.mtimes(Rf, Omega_f_dot)],
                           ["R", "pc"], ["omega_d", "alpha_d"])

    def derive(self, model, x, R, k, pc) -> dict:
        """The steps of the module docstring, in the given expressions.

        Parameters
        ----------
        model : QuadrotorModel
        x : casadi.SX
            Plant state (eq 3.25 order).
        R : casadi.SX
            The 6 x 5 reference matrix (rows :data:`~quadctl.controllers.base.REF_CHANNELS`,
            derivative orders 0..4).
        k, pc : casadi.SX
            Gains and believed parameters.

        Returns
        -------
        dict
            ``"u"`` (4; feasible with ``saturation="priority"``), ``"thrust"`` (as derived), ``"moment"`` (3, body, [N m]),
            ``"F_des"`` (3), ``"R_des"`` (vec of the 3 x 3), ``"e_R"``,
            ``"e_Omega"``, ``"omega_d"``, ``"alpha_d"``, ``"Omega"`` (the body
            rates), ``"R"`` (vec of the rotation).
        """
        K = GeometricGains.symbols(k)
        P = model.param_dict(pc)
        m, g, l = P["mass"], P["g"], P["arm_length"]
        J = ca.vertcat(ca.horzcat(P["Ixx"], P["Ixy"], P["Ixz"]),
                       ca.horzcat(P["Ixy"], P["Iyy"], P["Iyz"]),
                       ca.horzcat(P["Ixz"], P["Iyz"], P["Izz"]))
        Kv = {t: ca.vertcat(*[K[f"{t}_{d}"] for d in _DIMS]) for t in _TERMS}
        Rot = rotation_matrix(x[0], x[2], x[4])
        Omega = model.body_rates(x)
        pos = ca.vertcat(*[x[c.index] for c in _AXES])
        vel = ca.vertcat(*[x[c.rate_index] for c in _AXES])
        rows = [reference_row(c) for c in _AXES]
        r = [ca.vertcat(*[R[i, o] for i in rows]) for o in range(3)]
        yaw = reference_row(_YAW)
        psi_d, dpsi_d = R[yaw, 0], R[yaw, 1]

        e_x, e_v = pos - r[0], vel - r[1]
        F = m * (-Kv["kx"] * e_x - Kv["kv"] * e_v + r[2] + ca.vertcat(0, 0, g))
        thrust = ca.dot(F, Rot[:, 2])
        Rd = desired_attitude(F, psi_d)
        e_R = attitude_error(Rot, Rd)
        JOmega = ca.mtimes(J, Omega)
        if self.feedforward == "rotorpy":
            omega_d = alpha_d = ca.SX.zeros(3)
            e_W = Omega - ca.vertcat(0, 0, dpsi_d)
            ff = 0
        else:
            omega_d, alpha_d = self.feedforward_function(model)(R, pc)
            Wd_b = ca.mtimes(Rot.T, omega_d)           # R^T R_d Omega_d
            e_W = Omega - Wd_b
            ff = -ca.mtimes(J, ca.cross(Omega, Wd_b) - ca.mtimes(Rot.T, alpha_d))
        M = (ca.mtimes(J, -Kv["kR"] * e_R - Kv["kOmega"] * e_W) + ca.cross(Omega, JOmega)
             + ff)
        u = ca.vertcat(thrust, M[0] / l, M[1] / l, M[2])
        if self.saturation == "priority":
            u = feasible_wrench(model, u, pc)
        return {"u": u, "thrust": thrust, "moment": M, "F_des": F, "R_des": ca.vec(Rd),
                "e_R": e_R, "e_Omega": e_W, "omega_d": omega_d, "alpha_d": alpha_d,
                "Omega": Omega, "R": ca.vec(Rot)}

    def function(self, model=None) -> ca.Function:
        """The law and its parts as one named CasADi Function.

        Parameters
        ----------
        model : QuadrotorModel, optional
            Default: ``QuadrotorModel()``.

        Returns
        -------
        casadi.Function
            ``geometric(x, R, k, pc) -> (U, thrust, moment, e_R, e_Omega, R_des,
            F_des, omega_d, alpha_d)`` (``R`` the 6 x 5 reference matrix,
            ``R_des`` column-major); ``.map(n)`` evaluates ``n`` samples at once.

        Examples
        --------
        >>> import numpy as np, quadctl as qc
        >>> f = qc.Geometric().function()
        >>> f.name_out()[:3]
        ['U', 'thrust', 'moment']
        """
        from ..model import QuadrotorModel

        model = QuadrotorModel() if model is None else model
        x = ca.SX.sym("x", model.nx)
        R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        k = ca.SX.sym("k", len(GeometricGains.names()))
        pc = ca.SX.sym("pc", model.np)
        p = self.derive(model, x, R, k, pc)
        names = ["U", "thrust", "moment", "e_R", "e_Omega", "R_des", "F_des", "omega_d",
                 "alpha_d"]
        outs = [p["u"]] + [p[n] for n in names[1:]]
        return ca.Function("geometric", [x, R, k, pc], outs, ["x", "R", "k", "pc"], names)

    def __repr__(self):
        g = ", ".join(f"{k}={v:g}" for k, v in self.gains.to_dict().items())
        sat = "" if self.saturation is None else f", saturation={self.saturation!r}"
        return f"Geometric({g}, feedforward={self.feedforward!r}{sat})"
