"""The nonlinear 6-DOF quadrotor model of chapter 3, built symbolically with CasADi.

Frames and signs (see ``docs/conventions.rst``):

* the inertial frame is z-up; the body-to-inertial rotation is eq 3.1 and the
  thrust acts along +z of the body, so ``r'' = (U1/m) R e3 - g e3`` (the
  third column of eq 3.1; eq 3.39 and the ``y`` row of eq 3.44 print a
  different, inconsistent ``y`` row);
* chapter 3 writes the same translational equations in NED (eq 3.38-3.40);
  they equal minus ours in all three axes, with the same Euler angles;
* the rotational dynamics are eq 3.32 (Euler rates taken as body rates), with
  the gyroscopic sign that follows from eqs 3.3 and 3.5 (eq 3.34 prints the
  opposite sign for the pitch term; the sliding-mode law 4.49 uses ours);
* yaw is driven by ``U4 / Izz`` (eq 3.35; eq 3.45's ``b3 = l / Izz`` is a
  typo since U4 is already a moment);
* the mixer is eqs 3.27-3.29, ``U3 = Kf (Omega1^2 - Omega3^2)``; eq 3.26 as
  printed is singular (a lost minus sign) and eq 3.12 has the opposite
  sign, which only renumbers rotors 1 and 3.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cached_property

import numpy as np
import casadi as ca

from ._compile import calls_a_function
from ._validate import named_vector as _named_vector
from ._validate import real as _real
from .airframes import Airframe, RotorLayout
from .params import PARAM_NAMES, QuadrotorParams, motor_coefficients_of

__all__ = [
    "QuadrotorModel",
    "STATE_NAMES",
    "DISTURBANCE_NAMES",
    "ACTUATIONS",
    "FIDELITIES",
    "ATTITUDES",
    "QUATERNION_STATE_NAMES",
    "QUATERNION_NAMES",
    "quaternion_from_euler",
    "euler_from_quaternion",
    "rotation_from_quaternion",
    "mixer_matrix",
    "priority_rotor_squares",
    "priority_wrench",
    "as_iosystem",
]

STATE_NAMES: tuple[str, ...] = (
    "phi", "dphi", "theta", "dtheta", "psi", "dpsi", "z", "dz", "x", "dx", "y", "dy")
"""Rigid-body state names in the order of eq 3.25 (angles in rad, z up)."""

DISTURBANCE_NAMES: tuple[str, ...] = ("fx", "fy", "fz", "tx", "ty", "tz", "wx", "wy", "wz")
"""Exogenous inputs: inertial-frame force ``fx, fy, fz`` [N], body torque
``tx, ty, tz`` [N m] and the inertial wind velocity ``wx, wy, wz`` [m/s] (z
up; read by the aerodynamic terms, ``QuadrotorModel(aerodynamics=True)``)."""

ACTUATIONS = ("wrench", "rotor_speed", "voltage")
FIDELITIES = ("thesis", "exact")
ATTITUDES = ("quaternion", "euler")

QUATERNION_NAMES: tuple[str, ...] = ("qw", "qx", "qy", "qz")
"""The entries of the attitude quaternion (Hamilton convention, body to inertial)."""

QUATERNION_STATE_NAMES: tuple[str, ...] = QUATERNION_NAMES + (
    "p", "q", "r", "z", "dz", "x", "dx", "y", "dy")
"""The integrated rigid-body state of ``attitude="quaternion"``: the unit
quaternion ``qw, qx, qy, qz`` (Hamilton, body to inertial), the body rates
``p, q, r`` [rad/s], then the altitude, position and velocities of eq 3.25."""

_INPUT_NAMES = {
    "wrench": ("U1", "U2", "U3", "U4"),
    "rotor_speed": ("Omega1", "Omega2", "Omega3", "Omega4"),
    "voltage": ("v1", "v2", "v3", "v4"),
}
_INPUT_UNITS = {
    "wrench": ("N", "N", "N", "N m"),
    "rotor_speed": ("rad/s",) * 4,
    "voltage": ("V",) * 4,
}


def _times(k: float, v):
    """``k v`` for a constant ``k``, written without the product where ``k``
    is 0 or +-1 (so the "+" frame's expressions are eq 3.26's)."""
    if k == 0:
        return 0
    if k == 1:
        return v
    if k == -1:
        return -v
    return k * v


def mixer_matrix(Kf, Km, layout=None):
    """The mixer ``U = M Omega^2`` of a rotor layout (eqs 3.26-3.29 for the "+" frame).

    ``M = diag(Kf, Kf, Kf, Km) G`` with ``G`` the layout's matrix
    (:meth:`~quadctl.airframes.RotorLayout.matrix`).  For the thesis's "+"
    frame (the default): ``U1 = Kf sum Omega_i^2``, ``U2 = Kf (Omega4^2 -
    Omega2^2)``, ``U3 = Kf (Omega1^2 - Omega3^2)``, ``U4 = Km (Omega1^2 -
    Omega2^2 + Omega3^2 - Omega4^2)``.  Works on floats (returns numpy) and
    on CasADi symbols (returns a CasADi matrix).

    Parameters
    ----------
    Kf, Km : float or casadi.SX
        Thrust and drag-moment coefficients.
    layout : RotorLayout or {"+", "x"}, optional
        The rotor geometry (default the thesis's "+" frame).

    Returns
    -------
    numpy.ndarray or casadi.SX
        The 4 x 4 matrix ``M``.

    Examples
    --------
    >>> M = mixer_matrix(1.0, 0.1)
    >>> M[0].tolist()
    [1.0, 1.0, 1.0, 1.0]
    """
    G = RotorLayout.of("+" if layout is None else layout).matrix()
    k = (Kf, Kf, Kf, Km)
    rows = [[_times(G[i, j], k[i]) for j in range(4)] for i in range(4)]
    if isinstance(Kf, (ca.SX, ca.MX)) or isinstance(Km, (ca.SX, ca.MX)):
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])
    return np.array(rows, dtype=float)


def _mixer_inverse_matrix(Kf, Km, layout=None):
    """The exact inverse of :func:`mixer_matrix`, ``G^-1 diag(1/Kf, 1/Kf, 1/Kf, 1/Km)``
    (eq 3.27 for the "+" frame: ``1/(4 Kf)``, ``1/(2 Kf)``, ``1/(4 Km)``)."""
    Gi = RotorLayout.of("+" if layout is None else layout).inverse()
    k = (Kf, Kf, Kf, Km)
    rows = [[0 if Gi[i, j] == 0 else Gi[i, j] / k[j] for j in range(4)] for i in range(4)]
    if isinstance(Kf, (ca.SX, ca.MX)) or isinstance(Km, (ca.SX, ca.MX)):
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])
    return np.array(rows, dtype=float)


def _clip_omega_sq(w2, lo2, hi2):
    """Squared rotor speeds clipped to ``[lo2, hi2] = [omega_min^2, omega_max^2]``."""
    return ca.fmin(ca.fmax(w2, lo2), hi2)


def priority_rotor_squares(U, Kf, Km, omega_min, omega_max, w2=None, layout=None):
    """Squared rotor speeds of a wrench made feasible with attitude priority.

    The wrench's squared rotor speeds (eq 3.27) are split into the
    collective share ``a = U1 / (4 Kf)`` (the same for every rotor) and the
    torque shares ``t = M^-1 U - a``.  The torques are kept; where their
    spread ``max t - min t`` exceeds the rotors' range
    ``omega_max^2 - omega_min^2`` they are scaled down together (the three
    torques keep their ratios); then the collective share is moved into the
    range that leaves every rotor within its limits.  A feasible wrench is
    returned unchanged (to rounding); with ``omega_max = inf`` only the
    lower limit acts (a wrench that needs a negative ``Omega^2`` gets more
    collective thrust).  The attitude-priority desaturation of flight
    stacks; used by
    ``QuadrotorModel(allocation="priority")`` and by the derived laws'
    ``saturation="priority"``.

    Parameters
    ----------
    U : casadi.SX
        Wrench ``(U1, U2, U3, U4)`` [N, N m, N m, N m].
    Kf, Km : float or casadi.SX
        Thrust and drag-moment coefficients.
    omega_min, omega_max : float or casadi.SX
        Rotor-speed limits [rad/s] (``omega_max`` may be ``inf``).
    w2 : casadi.SX, optional
        ``M^-1 U`` if already computed.
    layout : RotorLayout or {"+", "x"}, optional
        The rotor geometry (default "+").  Where the rotors' shares of the
        collective thrust differ (unequal thrust factors), the collective
        share moves along the first column of the inverse mixer and each
        rotor's limits are taken in units of its share.

    Returns
    -------
    casadi.SX
        ``Omega^2`` of the four rotors, within ``[omega_min^2, omega_max^2]``
        up to rounding (clip them for exactness).

    Examples
    --------
    >>> import numpy as np
    >>> U = ca.DM([12.0, 0.0, 0.0, 0.02])      # more thrust than 2 x hover allows
    >>> w2 = np.asarray(ca.evalf(priority_rotor_squares(U, 3.13e-5, 7.5e-7, 0.0, 319.0)))
    >>> bool(w2.max() <= 319.0 ** 2 + 1e-6)
    True
    >>> M = mixer_matrix(3.13e-5, 7.5e-7)
    >>> float(np.round((M @ w2)[3, 0], 6))     # the yaw torque is kept
    0.02
    """
    lo2, hi2 = omega_min**2, omega_max**2
    w2_cmd = ca.mtimes(_mixer_inverse_matrix(Kf, Km, layout), U) if w2 is None else w2
    e = 4.0 * RotorLayout.of("+" if layout is None else layout).inverse()[:, 0]
    if not np.all(e == 1.0):
        return _priority_general(U, Kf, w2_cmd, lo2, hi2, e)
    a = U[0] / (4 * Kf)  # collective share: w2_cmd = a + t
    tq = w2_cmd - a
    tmin, tmax = ca.mmin(tq), ca.mmax(tq)
    # torques scaled down where their spread exceeds the range; a safe
    # division: both branches, and their derivatives, stay finite
    # (room is inf without an upper speed limit, the spread 0 at hover)
    span, room = tmax - tmin, hi2 - lo2
    wide = span > room
    scale = ca.if_else(wide, room, 1.0) / ca.if_else(wide, span, 1.0)
    a = ca.fmin(ca.fmax(a, lo2 - scale * tmin), hi2 - scale * tmax)
    return a + scale * tq


def _priority_general(U, Kf, w2_cmd, lo2, hi2, e):
    """:func:`priority_rotor_squares` where rotor ``j`` takes the share ``e_j / 4``
    of the collective thrust: ``w2_cmd = a e + t``; in units of the shares,
    ``v = t / e`` must fit ``[lo2 / e, hi2 / e]``."""
    a = U[0] / (4 * Kf)
    ev = ca.DM(e)
    v = (w2_cmd - a * ev) / ev
    lo_v, hi_v = lo2 / ev, hi2 / ev
    span = ca.mmax(v) - ca.mmin(v)
    room = ca.mmin(hi_v) - ca.mmax(lo_v)
    wide = span > room
    scale = ca.if_else(wide, room, 1.0) / ca.if_else(wide, span, 1.0)
    a = ca.fmin(ca.fmax(a, ca.mmax(lo_v - scale * v)), ca.mmin(hi_v - scale * v))
    return (a + scale * v) * ev


def priority_wrench(U, Kf, Km, omega_min, omega_max, layout=None):
    """A wrench made feasible with attitude priority: ``U`` itself if the
    rotors can deliver it, else the wrench of :func:`priority_rotor_squares`.

    Parameters
    ----------
    U : casadi.SX
        Wrench ``(U1..U4)``.
    Kf, Km, omega_min, omega_max : float or casadi.SX
        As :func:`priority_rotor_squares`.
    layout : RotorLayout or {"+", "x"}, optional
        The rotor geometry (default "+").

    Returns
    -------
    casadi.SX
        Exactly ``U`` where every ``Omega_i^2`` of eq 3.27 is within
        ``[omega_min^2, omega_max^2]``; otherwise ``M clip(Omega^2)`` of the
        priority allocation.

    Examples
    --------
    >>> U = priority_wrench(ca.DM([20.0, 0.1, 0.0, 0.0]), 3.13e-5, 7.5e-7, 0.0, 319.0)
    >>> [round(float(v), 2) for v in ca.evalf(U).full().ravel()]   # 2 x hover less the roll
    [12.54, 0.1, 0.0, 0.0]
    """
    lo2, hi2 = omega_min**2, omega_max**2
    w2_cmd = ca.mtimes(_mixer_inverse_matrix(Kf, Km, layout), U)
    ok = ca.logic_and(ca.mmin(w2_cmd) >= lo2, ca.mmax(w2_cmd) <= hi2)
    w2 = _clip_omega_sq(priority_rotor_squares(U, Kf, Km, omega_min, omega_max, w2_cmd,
                                               layout), lo2, hi2)
    return ca.if_else(ok, U, ca.mtimes(mixer_matrix(Kf, Km, layout), w2))


def _sqrt0(w2):
    """``sqrt(w2)`` for ``w2 >= 0`` whose derivative is finite everywhere.

    At ``w2 = 0`` (a rotor clipped to ``omega_min = 0``) the derivative of
    ``sqrt`` is infinite and, times the clip's zero slope, NaN.  Here
    ``sqrt(w2 + e) - sqrt(e)`` with ``e = 1e-300``: exactly 0 at 0 and, in
    floating point, exactly ``sqrt(w2)`` wherever ``sqrt(w2) > 1e-134``,
    with a finite slope everywhere (0 at a clipped rotor); two operations
    per rotor in the hot loop.
    """
    return ca.sqrt(w2 + _SQRT_EPS) - _SQRT_EPS_ROOT


_SQRT_EPS = 1e-300
_SQRT_EPS_ROOT = math.sqrt(_SQRT_EPS)


class _Lib:
    """The elementary functions of CasADi or of numpy, for formulas written once."""

    def __init__(self, sym: bool):
        self.sin, self.cos = (ca.sin, ca.cos) if sym else (np.sin, np.cos)
        self.atan2, self.sqrt = (ca.atan2, ca.sqrt) if sym else (np.arctan2, np.sqrt)


def _lib(*values) -> _Lib:
    return _Lib(any(isinstance(v, (ca.SX, ca.MX)) for v in values))


def quaternion_from_euler(phi, theta, psi):
    """The unit quaternion ``(qw, qx, qy, qz)`` of the ZYX Euler angles (eq 3.1's ``R``).

    ``q = q_z(psi) (x) q_y(theta) (x) q_x(phi)`` (Hamilton product), so
    :func:`rotation_from_quaternion` of it is :func:`rotation_matrix`
    ``(phi, theta, psi)``.  CasADi or numpy (arrays: elementwise), as
    ``rotation_matrix``.

    Returns
    -------
    tuple
        ``(qw, qx, qy, qz)``.

    Examples
    --------
    >>> import math
    >>> [round(float(v), 6) for v in quaternion_from_euler(math.pi, 0.0, 0.0)]   # upside down
    [0.0, 1.0, 0.0, 0.0]
    """
    L = _lib(phi, theta, psi)
    cr, sr = L.cos(phi / 2), L.sin(phi / 2)
    cp, sp = L.cos(theta / 2), L.sin(theta / 2)
    cy, sy = L.cos(psi / 2), L.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def rotation_from_quaternion(q):
    """Body-to-inertial rotation of a quaternion ``(qw, qx, qy, qz)``, normalised
    on the way (``R`` of ``q / |q|``), as a CasADi 3 x 3 matrix."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    k = 2 / ca.sumsqr(q)
    return ca.vertcat(
        ca.horzcat(1 - k * (y * y + z * z), k * (x * y - w * z), k * (x * z + w * y)),
        ca.horzcat(k * (x * y + w * z), 1 - k * (x * x + z * z), k * (y * z - w * x)),
        ca.horzcat(k * (x * z - w * y), k * (y * z + w * x), 1 - k * (x * x + y * y)))


def euler_from_quaternion(qw, qx, qy, qz):
    """ZYX Euler angles ``(phi, theta, psi)`` of a quaternion (not necessarily unit).

    From ``R(q)``: ``phi = atan2(R32, R33)``, ``theta = atan2(-R31,
    hypot(R11, R21))``, ``psi = atan2(R21, R11)`` (the two-argument forms,
    which stay accurate near 90 degrees of pitch where ``asin`` does not).
    CasADi or numpy (arrays: elementwise).

    Examples
    --------
    >>> q = quaternion_from_euler(0.3, 1.5707, -0.2)        # 0.0001 rad short of 90 deg
    >>> [round(float(a), 9) for a in euler_from_quaternion(*q)]
    [0.3, 1.5707, -0.2]
    """
    return _euler_state(qw, qx, qy, qz)[:3]


def _rotation_entries(w, x, y, z):
    """``n R11, n R21, n R31, n R32, n R33``, ``c = n cos(theta)`` and ``n = |q|^2`` of
    a quaternion (``R`` the rotation of ``q / |q|``, :func:`rotation_from_quaternion`)."""
    L = _lib(w, x, y, z)
    r11, r21 = w * w + x * x - y * y - z * z, 2 * (x * y + w * z)
    r31, r32, r33 = 2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z
    return r11, r21, r31, r32, r33, L.sqrt(r11 * r11 + r21 * r21), w * w + x * x + y * y + z * z


def _euler_state(qw, qx, qy, qz, p=0.0, q=0.0, r=0.0):
    """``(phi, theta, psi, phi', theta', psi')`` of a quaternion and the body rates.

    The rates are ``R_tau^-1 (p, q, r)`` (eq 3.2 inverted) written in the
    entries ``n R_ij`` of the unnormalised quaternion's rotation (``n =
    |q|^2``): with ``c = n cos(theta)``, ``sin(phi) = n R32 / c``,
    ``cos(phi) = n R33 / c`` and ``tan(theta) = -n R31 / c``, so no sine or
    cosine is evaluated.  CasADi or numpy.
    """
    L = _lib(qw, qx, qy, qz)
    r11, r21, r31, r32, r33, c, n = _rotation_entries(qw, qx, qy, qz)
    a = q * r32 + r * r33            # c (q sin(phi) + r cos(phi))
    c2 = c * c
    return (L.atan2(r32, r33), L.atan2(-r31, c), L.atan2(r21, r11),
            p - r31 * a / c2, (q * r33 - r * r32) / c, n * a / c2)


def _body_rates(phi, theta, dphi, dtheta, dpsi):
    """``(p, q, r) = R_tau eta'`` (eq 3.2), CasADi or numpy."""
    L = _lib(phi, theta, dphi, dtheta, dpsi)
    sf, cf, st, ct = L.sin(phi), L.cos(phi), L.sin(theta), L.cos(theta)
    return dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi


def _body_acceleration(w, U, omega_r, P, torque):
    """``omega'`` of the rigid body in body rates ``w`` [rad/s]: ``J w' + w x J w + w x
    [0, 0, Jr Omega_r] = M`` with the full inertia tensor ``J`` and the moments ``M =
    (l U2, l U3, U4) - diag(kr) w + torque`` (the rotational drag of eq 3.6 acts on
    the body rates).  ``J``'s inverse depends on the parameters only: the compiled
    loop computes it once per run."""
    Ixx, Iyy, Izz, l = P["Ixx"], P["Iyy"], P["Izz"], P["arm_length"]
    drag = ca.vertcat(P["kr_x"] * w[0], P["kr_y"] * w[1], P["kr_z"] * w[2])
    M = ca.vertcat(l * U[1], l * U[2], U[3]) - drag + torque
    J = ca.vertcat(ca.horzcat(Ixx, P["Ixy"], P["Ixz"]), ca.horzcat(P["Ixy"], Iyy, P["Iyz"]),
                   ca.horzcat(P["Ixz"], P["Iyz"], Izz))
    hr = ca.vertcat(0, 0, P["Jr"] * omega_r)
    return ca.mtimes(ca.inv(J), M - ca.cross(w, ca.mtimes(J, w)) - ca.cross(w, hr))


def _evaluate_rewritten(fn, args, special):
    """Evaluate the SX Function ``fn`` on the SX ``args`` instruction by instruction,
    where a unary operation of ``special[(input, entry)]`` applied to that input entry
    itself gives the expression given there instead."""
    w, origin = {}, {}
    outs = [ca.SX(fn.sparsity_out(j)) for j in range(fn.n_out())]
    for k in range(fn.n_instructions()):
        op, i, o = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_INPUT:
            w[o[0]], origin[o[0]] = args[i[0]][i[1]], (i[0], i[1])
            continue
        if op == ca.OP_OUTPUT:
            outs[o[0]].nz[o[1]] = w[i[0]]
            continue
        if op == ca.OP_CONST:
            val = ca.SX(fn.instruction_constant(k))
        elif len(i) == 1:
            rule = special.get(origin.get(i[0]), {})
            val = rule[op] if op in rule else ca.SX.unary(op, w[i[0]])
        else:
            val = ca.SX.binary(op, w[i[0]], w[i[1]])
        w[o[0]] = val
        origin.pop(o[0], None)
    return outs


def _rotors(x):
    """The rotor-speed states of a state vector: its last four entries."""
    n = x.shape[0]
    return x[n - 4:n]


def _is_casadi(*values) -> bool:
    return any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in values)


def rotation_matrix(phi, theta, psi):
    """Body-to-inertial rotation of eq 3.1 (ZYX Euler angles), CasADi or numpy."""
    L = _lib(phi, theta, psi)
    sym = L.sin is ca.sin
    c, s = L.cos, L.sin
    cf, sf, ct, st, cp, sp = c(phi), s(phi), c(theta), s(theta), c(psi), s(psi)
    rows = [
        [cp * ct, cp * sf * st - sp * cf, sp * sf + cp * cf * st],
        [sp * ct, cf * cp + sf * st * sp, sp * cf * st - cp * sf],
        [-st, sf * ct, cf * ct],
    ]
    if sym:
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])
    return np.array(rows)


class QuadrotorModel:
    """Symbolic nonlinear quadrotor model (thesis chapter 3).

    Parameters
    ----------
    params : QuadrotorParams or Airframe, optional
        Nominal parameters (Table 3.1 by default), or an
        :class:`~quadctl.airframes.Airframe` (its parameters and its rotor
        layout).  They are only the *default values* of the symbolic
        parameter vector ``p``: every compiled function takes ``p`` as an
        input, so a mass or inertia change needs no rebuild.
    actuation : {"wrench", "rotor_speed", "voltage"}
        What the input vector is.  ``"wrench"``: ``U1..U4`` of eq 3.26,
        turned into squared rotor speeds by the inverse mixer (eq 3.27),
        clipped to ``[omega_min^2, omega_max^2]`` and mixed back, so a
        command that needs a negative ``Omega^2`` is applied as the nearest
        feasible one and flagged.  ``"rotor_speed"``: ``Omega1..4`` [rad/s],
        clipped to the speed limits.  ``"voltage"``: motor voltages; the four
        rotor speeds become states obeying the DC-motor law eq 3.24, and the
        speed limits act as the supply's voltage range (the steady-state
        voltages of eq 3.24 at ``omega_min`` and ``omega_max``).
    ideal_actuators : bool
        Wrench and voltage levels.  ``True`` applies the command exactly.  At
        the wrench level even where it needs a negative ``Omega^2`` (the
        thesis states no rotor limit, and its PID runs command ``U`` without
        a word on the rotors): the infeasible rotors are still flagged in
        ``saturated``, and the rotor speeds reported (and used in the
        gyroscopic term) are ``sign(Omega^2) sqrt(|Omega^2|)``.  At the
        voltage level the motor voltages are not clipped to the supply's
        range (eq 3.24 states none): a negative voltage brakes a motor, and
        the voltages outside the range are flagged.  ``False`` (default)
        clips to the feasible set.
    allocation : {"clip", "priority"}
        Wrench level only: how an infeasible command is made feasible.
        ``"clip"`` (default) clips each rotor's ``Omega^2`` to the speed
        limits, which distorts the torques.  ``"priority"`` keeps the three
        torques and moves the collective thrust into the feasible range (the
        attitude-priority desaturation of flight stacks); where the torques
        alone exceed the rotors' range they are scaled down together.
    fidelity : {"exact", "thesis"}
        ``"exact"`` (default): rigid-body dynamics in
        body rates ``omega = R_tau eta'`` (eq 3.2) written back in Euler
        rates, ``eta'' = R_tau^-1 (omega' - R_tau' eta')``; the state vector
        is the same.  The full inertia tensor (products of inertia
        ``Ixy, Ixz, Iyz``) enters the exact form only.  It agrees with an
        independent simulator (RotorPy) to about 1e-11 m.  ``"thesis"``:
        Euler rates taken as body rates, eqs 3.31-3.35, the form the thesis
        simulates (``quadctl reproduce`` pins it): off by metres in a
        vigorous manoeuvre, by centimetres at 8 degrees of tilt.
    layout : RotorLayout or {"+", "x"}, optional
        The rotor geometry (:class:`~quadctl.airframes.RotorLayout`): the
        mixer and its inverse, the moment arms of the aerodynamic forces and
        the spins in the gyroscopic term follow from it.  Default the
        thesis's "+" frame, or the airframe's when ``params`` is an
        :class:`~quadctl.airframes.Airframe`.
    aerodynamics : bool
        Add rotor drag (the H-force), translational lift and parasitic drag
        as functions of the air-relative velocity (the wind inputs ``wx, wy,
        wz`` included), see :meth:`aerodynamic_wrench`.  Default ``False``
        (the thesis's model has none).  The derived laws design on the model
        without these terms.
    motor_lag : bool, optional
        At the wrench and rotor-speed levels, make the rotor speeds states
        that follow the commanded speeds with the first-order time constant
        ``params.tau_m`` (rate-limited by ``params.omega_rate_max``).
        Default: on where ``params.tau_m > 0``.
    attitude : {"quaternion", "euler"}, optional
        What the simulations integrate.  ``"quaternion"`` (the default of
        the exact form): the unit quaternion and the body rates
        (:data:`QUATERNION_STATE_NAMES`, see :meth:`integrated_dynamics`),
        which have no singularity: a flip can be flown.  ``"euler"`` (the
        thesis's form's only choice): the Euler angles and their rates of
        eq 3.25, singular at 90 degrees of pitch.  Either way the *states*
        of the model (:attr:`state_names`, :attr:`f`, :meth:`rhs`,
        linearizations, the laws' input, the results' ``x``) are those of
        eq 3.25; a quaternion model publishes its attitude as ZYX Euler
        angles (:meth:`published_state`).  A run ends when the vehicle
        tilts beyond 90 degrees (``|phi|`` or ``|theta|`` past pi/2: upside
        down), unless the scenario bounds ``phi`` and ``theta`` otherwise
        (``bounds={"phi": inf, "theta": inf}``: an Euler-angle model stays
        bounded by its singularity).

    Attributes
    ----------
    params : QuadrotorParams
        The nominal parameters (default value of ``p``).
    actuation, fidelity, ideal_actuators, allocation, layout, aerodynamics, motor_lag, attitude
        The constructor options.
    integrated_state_names : tuple of str
        What a simulation integrates: :attr:`state_names` for
        ``attitude="euler"``, :data:`QUATERNION_STATE_NAMES` (plus the rotor
        speeds) for ``"quaternion"``.
    n_integrated : int
        Their number.
    s : casadi.SX
        Their symbols (:attr:`x` for an Euler-angle model).
    f_integrated : casadi.Function
        ``f_integrated(s, u, p, d) -> sdot`` (:attr:`f` for an Euler-angle
        model).
    state_names : tuple of str
        :data:`STATE_NAMES` (eq 3.25), plus ``Omega1..Omega4`` [rad/s] at
        the voltage level or with a motor lag.
    input_names, input_units : tuple of str
        ``U1..U4`` [N, N, N, N m], ``Omega1..Omega4`` [rad/s] or
        ``v1..v4`` [V], by actuation.
    param_names, disturbance_names : tuple of str
        :data:`~quadctl.params.PARAM_NAMES` and :data:`DISTURBANCE_NAMES`.
    nx, nu, np, nd : int
        Numbers of states (12, or 16 with rotor-speed states), inputs (4),
        parameters and exogenous inputs (9: force, torque, wind).
    x, u, p, d : casadi.SX
        State, input, parameter and disturbance symbols.
    f : casadi.Function
        ``f(x, u, p, d) -> xdot``.
    actuator : casadi.Function
        ``actuator(x, u, p) -> (U, omega, saturated)``: applied wrench, rotor
        speeds and per-rotor saturation flags.
    mixer, mixer_inverse : casadi.Function
        ``mixer(omega_sq, p) -> U`` (eq 3.26) and its inverse (eq 3.27).

    Examples
    --------
    >>> import numpy as np
    >>> from quadctl import QuadrotorModel
    >>> m = QuadrotorModel()
    >>> x = m.hover_state(z=3.0)
    >>> float(np.max(np.abs(m.rhs(x, m.hover_input()))))
    0.0
    """

    def __init__(self, params: QuadrotorParams | Airframe | None = None, actuation: str = "wrench",
                 fidelity: str = "exact", ideal_actuators: bool = False,
                 allocation: str = "clip", layout=None, aerodynamics: bool = False,
                 motor_lag: bool | None = None, attitude: str | None = None):
        if params is None:
            params = QuadrotorParams()
        if isinstance(params, Airframe):
            if layout is not None and RotorLayout.of(layout) != params.layout:
                raise ValueError(f"layout={layout!r} contradicts the airframe's layout "
                                 f"{params.layout!r}; give one of them")
            layout, params = params.layout, params.params
        if not isinstance(params, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams or an Airframe, got "
                            f"{type(params).__name__}")
        layout = RotorLayout.of("+" if layout is None else layout)
        if not isinstance(aerodynamics, bool):
            raise TypeError(f"aerodynamics must be a bool, got {aerodynamics!r}")
        if motor_lag is None:
            motor_lag = params.tau_m > 0 and actuation != "voltage"
        if not isinstance(motor_lag, bool):
            raise TypeError(f"motor_lag must be a bool or None, got {motor_lag!r}")
        if actuation not in ACTUATIONS:
            raise ValueError(f"actuation must be one of {ACTUATIONS}, got {actuation!r}")
        if fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
        if attitude is None:
            attitude = "euler" if fidelity == "thesis" else "quaternion"
        if attitude not in ATTITUDES:
            raise ValueError(f"attitude must be one of {ATTITUDES}, got {attitude!r}")
        if attitude == "quaternion" and fidelity == "thesis":
            raise ValueError("attitude='quaternion' needs fidelity='exact': the thesis's form "
                             "(eqs 3.31-3.35) is written in Euler angles and their rates")
        if not isinstance(ideal_actuators, bool):
            raise TypeError(f"ideal_actuators must be a bool, got {ideal_actuators!r}")
        if ideal_actuators and actuation == "rotor_speed":
            raise ValueError("ideal_actuators=True is for actuation='wrench' (the wrench "
                             "applied exactly) or 'voltage' (an unbounded supply), got "
                             "actuation='rotor_speed'")
        if allocation not in ("clip", "priority"):
            raise ValueError(f"allocation must be 'clip' or 'priority', got {allocation!r}")
        if allocation != "clip" and (actuation != "wrench" or ideal_actuators):
            raise ValueError("allocation='priority' needs actuation='wrench' and "
                             "ideal_actuators=False")
        if motor_lag and actuation == "voltage":
            raise ValueError("motor_lag=True is for the wrench and rotor-speed levels; the "
                             "voltage level has the DC-motor law eq 3.24 (actuation='voltage')")
        if motor_lag and ideal_actuators:
            raise ValueError("motor_lag=True needs rotors, not ideal_actuators=True")
        if motor_lag and not params.tau_m > 0:
            raise ValueError(f"motor_lag=True needs a motor time constant: params.tau_m must be "
                             f"positive, got tau_m={params.tau_m!r}")
        self.layout = layout
        self.aerodynamics = aerodynamics
        self.motor_lag = motor_lag
        self.allocation = allocation
        self.ideal_actuators = ideal_actuators
        self.params = params
        self.actuation = actuation
        self.fidelity = fidelity
        self.attitude = attitude
        self.param_names = PARAM_NAMES
        self.rigid_state_names = STATE_NAMES
        extra = (("Omega1", "Omega2", "Omega3", "Omega4")
                 if actuation == "voltage" or motor_lag else ())
        self.state_names = STATE_NAMES + extra
        self.integrated_state_names = (
            STATE_NAMES if attitude == "euler" else QUATERNION_STATE_NAMES) + extra
        self.n_integrated = len(self.integrated_state_names)
        self.input_names = _INPUT_NAMES[actuation]
        self.input_units = _INPUT_UNITS[actuation]
        self.disturbance_names = DISTURBANCE_NAMES
        self.nx, self.nu, self.np = len(self.state_names), 4, len(PARAM_NAMES)
        self.nd = len(DISTURBANCE_NAMES)

        self.x = ca.SX.sym("x", self.nx)
        self.u = ca.SX.sym("u", 4)
        self.p = ca.SX.sym("p", self.np)
        self.d = ca.SX.sym("d", self.nd)
        U, omega, sat = self.actuate(self.x, self.u, self.p)
        xdot = self.dynamics(self.x, U, omega, self.p, self.d,
                             u=self.apply_input_limits(self.u, self.p))
        self.f = ca.Function("f", [self.x, self.u, self.p, self.d], [xdot],
                             ["x", "u", "p", "d"], ["xdot"])
        if attitude == "euler":
            self.s, self.f_integrated = self.x, self.f
        else:
            self.s = ca.SX.sym("s", self.n_integrated)
            Us, omega_s, _ = self.actuate(self.s, self.u, self.p)
            sdot = self.integrated_dynamics(self.s, Us, omega_s, self.p, self.d,
                                            u=self.apply_input_limits(self.u, self.p))
            self.f_integrated = ca.Function("f_integrated", [self.s, self.u, self.p, self.d],
                                            [sdot], ["s", "u", "p", "d"], ["sdot"])
        self.actuator = ca.Function("actuator", [self.x, self.u, self.p], [U, omega, sat],
                                    ["x", "u", "p"], ["U", "omega", "saturated"])
        w2 = ca.SX.sym("omega_sq", 4)
        P = self.param_dict(self.p)
        self.mixer = ca.Function("mixer", [w2, self.p],
                                 [ca.mtimes(mixer_matrix(P["Kf"], P["Km"], layout), w2)],
                                 ["omega_sq", "p"], ["U"])
        Uc = ca.SX.sym("U", 4)
        self.mixer_inverse = ca.Function(
            "mixer_inverse", [Uc, self.p],
            [ca.mtimes(_mixer_inverse_matrix(P["Kf"], P["Km"], layout), Uc)], ["U", "p"],
            ["omega_sq"])

    @property
    def rotor_states(self) -> bool:
        """Whether the rotor speeds are states (the voltage level, or a motor lag)."""
        return self.actuation == "voltage" or self.motor_lag

    def omega_r(self, omega):
        """The rotors' net spin ``Omega_r = sum_j s_j Omega_j`` [rad/s] (eq 3.5 for the
        "+" frame: ``-Omega1 + Omega2 - Omega3 + Omega4``), with ``s_j`` the spins of
        :attr:`layout`.

        Parameters
        ----------
        omega : casadi.SX or array_like
            The four rotor speeds [rad/s].

        Returns
        -------
        casadi.SX or float

        Examples
        --------
        >>> float(QuadrotorModel().omega_r([1.0, 2.0, 3.0, 4.0]))
        2.0
        """
        out = 0
        for j, sj in enumerate(self.layout.spins):
            term = omega[j] if sj == 1 else -omega[j]
            out = term if j == 0 else out + term
        return out

    @cached_property
    def jacobians(self) -> ca.Function:
        """The Jacobians of :attr:`f`, built once per model and cached.

        ``jacobians(x, u, p, d) -> (A, B, Bd)`` with ``A = df/dx``,
        ``B = df/du`` and ``Bd = df/dd``: what linearization evaluates at an
        operating point.

        Returns
        -------
        casadi.Function
            Named ``"jacobians"``, inputs ``x, u, p, d``, outputs ``A, B, Bd``.

        Examples
        --------
        >>> m = QuadrotorModel()
        >>> J = m.jacobians
        >>> J.name_out(), J is m.jacobians
        (['A', 'B', 'Bd'], True)
        >>> B = J(m.hover_state(), m.hover_input(), m.params.to_vector(), [0] * 9)[1]
        >>> round(float(B[7, 0]), 4)                     # z'' = U1 / m at hover
        1.5385
        """
        xdot = self.f(self.x, self.u, self.p, self.d)
        return ca.Function(
            "jacobians", [self.x, self.u, self.p, self.d],
            [ca.jacobian(xdot, self.x), ca.jacobian(xdot, self.u), ca.jacobian(xdot, self.d)],
            ["x", "u", "p", "d"], ["A", "B", "Bd"])

    # -- symbolic building blocks -------------------------------------------
    def param_dict(self, p) -> dict:
        """Name -> entry of a parameter vector (symbolic or numeric).

        Parameters
        ----------
        p : casadi.SX or array_like
            Parameter vector, shape ``(np,)``, in the order of
            :data:`~quadctl.params.PARAM_NAMES` (SI units, see
            :class:`~quadctl.params.QuadrotorParams`).

        Returns
        -------
        dict
            Parameter name (``"mass"``, ``"Ixx"``, ``"Kf"``...) -> ``p[i]``.

        Examples
        --------
        >>> m = QuadrotorModel()
        >>> m.param_dict(m.p)["mass"]
        SX(p_0)
        >>> float(m.param_dict(m.params.to_vector())["arm_length"])
        0.23
        """
        return {n: p[i] for i, n in enumerate(PARAM_NAMES)}

    def state_dict(self, x) -> dict:
        """Name -> entry of a state vector (symbolic or numeric).

        Parameters
        ----------
        x : casadi.SX or array_like
            State vector, shape ``(nx,)``, in :attr:`state_names` order
            (angles [rad], rates [rad/s], positions [m], velocities [m/s]).

        Returns
        -------
        dict
            State name (``"phi"``, ``"dz"``...) -> ``x[i]``.

        Examples
        --------
        >>> m = QuadrotorModel()
        >>> m.state_dict(m.x)["dz"]
        SX(x_7)
        >>> float(m.state_dict(m.hover_state(z=3.0))["z"])
        3.0
        """
        return {n: x[i] for i, n in enumerate(self.state_names)}

    def actuate(self, x, u, p):
        """Turn an input into the applied wrench, rotor speeds and saturation flags.

        Parameters
        ----------
        x, u, p : casadi.SX
            State, input (in this model's actuation units) and parameters.

        Returns
        -------
        U : casadi.SX
            Applied ``U1..U4`` after clipping to the feasible rotor speeds.
        omega : casadi.SX
            Rotor speeds [rad/s].
        saturated : casadi.SX
            1.0 where rotor ``i``'s command was clipped, else 0.0.
        """
        P = self.param_dict(p)
        M = mixer_matrix(P["Kf"], P["Km"], self.layout)
        if self.motor_lag:
            # the command goes to the motors, the rotors turn at their state's speed
            sat = self._rotor_command(u, p)[3]
            omega = ca.fmax(_rotors(x), 0)
            return ca.mtimes(M, omega**2), omega, ca.if_else(sat, 1.0, 0.0)
        if self.actuation in ("wrench", "rotor_speed"):
            w2_cmd, w2, omega, sat = self._rotor_command(u, p)
            if self.ideal_actuators:
                return u, ca.sign(w2_cmd) * _sqrt0(ca.fabs(w2_cmd)), ca.if_else(sat, 1.0, 0.0)
        else:
            # voltage level: the speed limits are those of the motor's voltage range
            # (the steady-state voltages of eq 3.24 at omega_min, omega_max), see
            # motor_voltage(); the rotor speeds are states
            v_lo, v_hi = self._voltage_limits(P)
            sat = ca.logic_or(u < v_lo, u > v_hi)
            omega = ca.fmax(_rotors(x), 0)
            w2 = omega**2
        U = ca.mtimes(M, w2)
        return U, omega, ca.if_else(sat, 1.0, 0.0)

    def _rotor_command(self, u, p):
        """What a command asks of the rotors: ``(w2_cmd, w2, omega, sat)``.

        At the wrench level ``w2_cmd`` is the inverse mixer of the command
        (eq 3.27), ``w2`` its priority allocation (``allocation="priority"``)
        clipped to ``[omega_min^2, omega_max^2]``, ``omega`` its square root;
        at the rotor-speed level the command clipped to the speed limits
        (``w2_cmd`` is ``None``).  ``sat`` flags the rotors asked for more
        than their limits.  :meth:`actuate` applies it (or, with a motor lag,
        :meth:`dynamics` drives the motors with ``omega``); the last call's
        expressions are returned again for the same ``u`` and ``p``, so the
        two share them instead of building the inverse mixer twice.
        """
        memo = self.__dict__.get("_command_memo")
        if memo is not None and memo[0] is u and memo[1] is p:
            return memo[2]
        P = self.param_dict(p)
        lo, hi = P["omega_min"], P["omega_max"]
        if self.actuation == "rotor_speed":
            omega = ca.fmin(ca.fmax(u, lo), hi)
            out = (None, omega**2, omega, ca.logic_or(u < lo, u > hi))
        else:
            w2_cmd = ca.mtimes(_mixer_inverse_matrix(P["Kf"], P["Km"], self.layout), u)
            # relative tolerance: round-off of the inverse mixer is not saturation
            tol = 1e-9 * (P["mass"] * P["g"] / (4 * P["Kf"]))
            sat = ca.logic_or(w2_cmd < lo**2 - tol, w2_cmd > hi**2 + tol)
            w2a = w2_cmd
            if self.allocation == "priority":
                w2a = priority_rotor_squares(u, P["Kf"], P["Km"], lo, hi, w2_cmd, self.layout)
            w2 = _clip_omega_sq(w2a, lo**2, hi**2)
            out = (w2_cmd, w2, _sqrt0(w2), sat)
        self._command_memo = (u, p, out)
        return out

    def apply_input_limits(self, u, p):
        """The input the plant actually receives.

        At the voltage level, the commanded voltages clipped to the
        supply's range (the steady-state voltages of eq 3.24 at
        ``omega_min`` and ``omega_max``, see :meth:`actuate`; not clipped
        with ``ideal_actuators=True``); the identity otherwise (the wrench
        and rotor-speed levels clip inside :meth:`actuate`).  This is the ``u`` that :meth:`dynamics` feeds to
        the motor law.

        Parameters
        ----------
        u : casadi.SX or array_like
            Commanded input, shape (4,), in this model's actuation units
            (V at the voltage level).
        p : casadi.SX or array_like
            Parameter vector, shape ``(np,)``.

        Returns
        -------
        casadi.SX or casadi.DM
            The applied input, shape (4,) (``u`` itself unless at the
            voltage level).

        Examples
        --------
        >>> import numpy as np
        >>> mv = QuadrotorModel(actuation="voltage")          # omega_min = 0: v >= 0
        >>> v = mv.apply_input_limits(np.array([-1.0, 0.0, 5.0, 6.0]), mv.params.to_vector())
        >>> np.array(v).ravel().tolist()
        [0.0, 0.0, 5.0, 6.0]
        """
        if self.actuation != "voltage" or self.ideal_actuators:
            return u
        v_lo, v_hi = self._voltage_limits(self.param_dict(p))
        return ca.fmin(ca.fmax(u, v_lo), v_hi)

    def rotor_speeds(self, U, p):
        """Rotor speeds for a wrench command: the clipped inverse mixer.

        ``Omega = sqrt(clip(M^-1 U, omega_min^2, omega_max^2))`` with
        ``M^-1`` the inverse mixer of eq 3.27.  The one clipped inverse of
        the package: :meth:`adapt_command` and the derived laws' rotor-speed
        estimate use it (at the wrench level, :meth:`actuate` clips the same
        way unless ``ideal_actuators`` or ``allocation="priority"``).

        Parameters
        ----------
        U : casadi.SX or array_like
            Wrench ``U1..U4`` [N, N, N, N m], shape (4,).
        p : casadi.SX or array_like
            Parameter vector, shape ``(np,)``.

        Returns
        -------
        casadi.SX or numpy.ndarray
            ``Omega1..Omega4`` [rad/s], shape (4,) (numpy for numeric
            arguments).

        Examples
        --------
        >>> m = QuadrotorModel()
        >>> m.rotor_speeds(m.hover_input(), m.params.to_vector()).round(1).tolist()
        [225.7, 225.7, 225.7, 225.7]
        """
        if isinstance(p, ca.DM):
            p = np.asarray(p, dtype=float).ravel()
        if _is_casadi(U, p):
            P = self.param_dict(p)
            w2 = ca.mtimes(_mixer_inverse_matrix(P["Kf"], P["Km"], self.layout),
                           ca.vec(ca.vertcat(U)))
            return _sqrt0(_clip_omega_sq(w2, P["omega_min"] ** 2, P["omega_max"] ** 2))
        P = self.param_dict(self._pvec(p))
        U = _named_vector(U, np.zeros(4), _INPUT_NAMES["wrench"], "U")
        w2 = _mixer_inverse_matrix(P["Kf"], P["Km"], self.layout) @ U
        return np.sqrt(np.clip(w2, P["omega_min"] ** 2, P["omega_max"] ** 2))

    def adapt_command(self, u, output: str, p):
        """This model's input for a command given at level ``output``.

        A controller that outputs the wrench can drive a rotor-speed or a
        voltage-level model: the wrench goes through the clipped inverse
        mixer (:meth:`rotor_speeds`) and, at the voltage level, an ideal
        speed controller applies the steady-state voltage of eq 3.24 for
        those speeds, ``v = (r0 + r1 Omega + r2 Omega^2) / r3``.  A command
        already at the model's level is returned as it is.

        Parameters
        ----------
        u : casadi.SX
            The command, shape (4,), in the units of ``output``.
        output : {"wrench", "rotor_speed", "voltage"}
            The level of the command (a controller's ``output``).
        p : casadi.SX
            Parameter vector, shape ``(np,)`` (the parameters the adaptation
            believes, normally the controller's).

        Returns
        -------
        casadi.SX
            The model's input, shape (4,), in :attr:`input_units`.

        Raises
        ------
        ValueError
            For an unknown level, or a command that cannot drive this
            model (e.g. voltages for a wrench-level model); the message
            names both levels.

        Examples
        --------
        >>> import casadi as ca
        >>> mv = QuadrotorModel(actuation="rotor_speed")
        >>> w = mv.adapt_command([mv.params.mass * mv.params.g, 0, 0, 0], "wrench",
        ...                      mv.params.to_vector())
        >>> [round(float(v), 1) for v in ca.DM(w).full().ravel()]
        [225.7, 225.7, 225.7, 225.7]
        """
        if output not in ACTUATIONS:
            raise ValueError(f"output must be one of {ACTUATIONS}, got {output!r}")
        dst = self.actuation
        if output == dst:
            return u
        if output == "wrench":
            p = p if _is_casadi(p) else ca.DM(np.asarray(p, dtype=float).ravel())
            u = u if _is_casadi(u) else ca.DM(np.asarray(u, dtype=float).ravel())
            omega = self.rotor_speeds(u, p)
            if dst == "rotor_speed":
                return omega
            # an ideal speed controller: the steady-state voltage of eq 3.24
            r0, r1, r2, r3 = motor_coefficients_of(self.param_dict(p))
            return (r0 + r1 * omega + r2 * omega**2) / r3
        raise ValueError(f"a controller with {output!r} output cannot drive a model with "
                         f"actuation={dst!r}")

    def _voltage_limits(self, P):
        """Motor voltage range ``(v(omega_min), v(omega_max))``, eq 3.24 in steady state."""
        r0, r1, r2, r3 = motor_coefficients_of(P)
        lo, hi = P["omega_min"], P["omega_max"]
        v_lo = (r0 + r1 * lo + r2 * lo**2) / r3
        finite = hi < 1e300
        v_hi = ca.if_else(finite, (r0 + r1 * ca.if_else(finite, hi, 0)
                                   + r2 * ca.if_else(finite, hi, 0) ** 2) / r3, ca.inf)
        return v_lo, v_hi

    def rotational_acceleration(self, x, U, omega_r, p, torque=0):
        """Euler-angle accelerations ``(phi'', theta'', psi'')`` as a CasADi vector.

        ``fidelity="thesis"``: eq 3.32 solved for the accelerations (Euler
        rates taken as body rates, the ``a_i, b_i`` of eq 3.45);
        ``"exact"``: the rigid body in body rates written back in Euler
        rates (see the class docstring).  The moments are ``l U2``,
        ``l U3``, ``U4``, minus the rotational drag ``Kr eta'`` (eq 3.6),
        plus ``torque``.  Used by the model and by the symbolic control
        laws (sliding mode, backstepping).

        Parameters
        ----------
        x : casadi.SX
            State, shape ``(nx,)``; only the angles and their rates
            (entries 0-5) [rad, rad/s] are read.
        U : casadi.SX
            Applied wrench ``U1..U4`` [N, N, N, N m] (``U1`` is not read).
        omega_r : casadi.SX or float
            Relative rotor speed of eq 3.5, ``-Omega1 + Omega2 - Omega3 +
            Omega4`` [rad/s], in the gyroscopic term.
        p : casadi.SX or array_like
            Parameter vector, shape ``(np,)``.
        torque : casadi.SX or array_like, shape (3,), optional
            Extra body torque ``(tx, ty, tz)`` [N m] (the disturbance
            inputs); 0 for none.

        Returns
        -------
        casadi.SX
            Shape (3,), [rad/s^2].

        Examples
        --------
        >>> import casadi as ca
        >>> m = QuadrotorModel()
        >>> U = [m.params.mass * m.params.g, 0.1, 0.0, 0.0]      # U2 = 0.1 N
        >>> a = m.rotational_acceleration(m.hover_state(), U, 0.0, m.params.to_vector())
        >>> ca.evalf(a).full().ravel().round(4).tolist()           # l U2 / Ixx
        [3.0667, 0.0, 0.0]
        """
        P = self.param_dict(p)
        Ixx, Iyy, Izz, Jr, l = P["Ixx"], P["Iyy"], P["Izz"], P["Jr"], P["arm_length"]
        phi, dphi, theta, dtheta, psi, dpsi = (x[i] for i in range(6))
        tau = ca.vertcat(torque) if not isinstance(torque, (int, float)) else ca.SX.zeros(3)
        eta_d = ca.vertcat(dphi, dtheta, dpsi)
        if self.fidelity == "thesis":
            drag = ca.vertcat(P["kr_x"] * dphi, P["kr_y"] * dtheta, P["kr_z"] * dpsi)
            M = ca.vertcat(l * U[1], l * U[2], U[3]) - drag + tau
            # eq 3.32 solved for the accelerations, in the a_i, b_i of eq 3.45
            # (written as products with parameter-only factors, which the compiled
            # loop computes once instead of at every step)
            iIxx, iIyy, iIzz = 1 / Ixx, 1 / Iyy, 1 / Izz
            return ca.vertcat(
                M[0] * iIxx + ((Iyy - Izz) * iIxx) * dtheta * dpsi - (Jr * iIxx) * dtheta * omega_r,
                M[1] * iIyy + ((Izz - Ixx) * iIyy) * dphi * dpsi + (Jr * iIyy) * dphi * omega_r,
                M[2] * iIzz + ((Ixx - Iyy) * iIzz) * dphi * dtheta,
            )
        # exact rigid body in body rates omega = R_tau eta' (see _body_acceleration)
        Rt = self.euler_rate_matrix(phi, theta)
        w = ca.mtimes(Rt, eta_d)
        wdot = _body_acceleration(w, U, omega_r, P, tau)
        # d/dt R_tau times eta', written out (the angles may be expressions, not symbols)
        sf, cf, st, ct = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta)
        Rt_dot_v = ca.vertcat(
            -ct * dtheta * dpsi,
            -sf * dphi * dtheta + (cf * ct * dphi - sf * st * dtheta) * dpsi,
            -cf * dphi * dtheta + (-sf * ct * dphi - cf * st * dtheta) * dpsi)
        return ca.solve(Rt, wdot - Rt_dot_v)

    @staticmethod
    def euler_rate_matrix(phi, theta):
        """``R_tau`` of eq 3.2: body rates ``omega = R_tau (phi', theta', psi')``.

        Parameters
        ----------
        phi, theta : casadi.SX
            Roll and pitch [rad].

        Returns
        -------
        casadi.SX
            Shape (3, 3).
        """
        sf, cf, st, ct = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta)
        return ca.vertcat(ca.horzcat(1, 0, -st), ca.horzcat(0, cf, sf * ct),
                          ca.horzcat(0, -sf, cf * ct))

    def body_rates(self, x):
        """Body angular velocity ``(p, q, r)`` [rad/s] of a state: ``R_tau eta'``
        (eq 3.2) for ``fidelity="exact"``; the Euler rates themselves for the
        thesis's form (which takes them as body rates).

        Parameters
        ----------
        x : casadi.SX
            State.

        Returns
        -------
        casadi.SX
            Shape (3, 1).
        """
        eta_d = ca.vertcat(x[1], x[3], x[5])
        if self.fidelity == "thesis":
            return eta_d
        return ca.mtimes(self.euler_rate_matrix(x[0], x[2]), eta_d)

    def aerodynamic_wrench(self, x, omega, p, wind):
        """Rotor drag, translational lift and parasitic drag: the force and the body moment.

        The model of RotorPy (Folk et al. 2023), after Kai et al. (2017) and
        Faessler et al. (2018): with ``v_a = R^T (r' - w)`` the air-relative
        velocity in body axes, rotor ``j``'s hub moves through the air at
        ``v_j = v_a + omega x r_j`` and feels the H-force ``H_j = -Omega_j
        diag(k_d, k_d, k_z) v_j`` and the translational lift ``k_h (v_jx^2 +
        v_jy^2)`` along its axis; the body feels the parasitic drag ``D =
        -|v_a| diag(cd_x, cd_y, cd_z) v_a``.  The forces act at the hubs
        (``r_j`` of :attr:`layout` times ``l``), hence the moments.

        Parameters
        ----------
        x : casadi.SX
            State.
        omega : casadi.SX
            Rotor speeds [rad/s].
        p : casadi.SX
            Parameters (``k_d, k_z, k_h, cd_x, cd_y, cd_z``, ``arm_length``).
        wind : casadi.SX
            Inertial wind velocity ``(wx, wy, wz)`` [m/s] (z up).

        Returns
        -------
        force, moment : casadi.SX
            The force in inertial axes [N] (z up) and the body-axis moment
            [N m], shape (3, 1) each.
        """
        R = rotation_matrix(x[0], x[2], x[4])
        return self._aerodynamics(R, ca.vertcat(x[9], x[11], x[7]), self.body_rates(x), omega,
                                  self.param_dict(p), wind)

    def _aerodynamics(self, R, v, w, omega, P, wind):
        """:meth:`aerodynamic_wrench` from the rotation ``R``, the inertial velocity
        ``v = (dx, dy, dz)`` and the body rates ``w``."""
        va = ca.mtimes(R.T, v - ca.vertcat(wind))
        speed = _sqrt0(ca.sumsqr(va))
        force = -speed * ca.vertcat(P["cd_x"] * va[0], P["cd_y"] * va[1], P["cd_z"] * va[2])
        moment = ca.SX.zeros(3)
        l = P["arm_length"]
        for j, (px, py) in enumerate(self.layout.positions):
            r = ca.vertcat(px * l, py * l, 0)
            vj = va + ca.cross(w, r)
            fj = ca.vertcat(-omega[j] * P["k_d"] * vj[0], -omega[j] * P["k_d"] * vj[1],
                            -omega[j] * P["k_z"] * vj[2] + P["k_h"] * (vj[0]**2 + vj[1]**2))
            force = force + fj
            moment = moment + ca.cross(r, fj)
        return ca.mtimes(R, force), moment

    def translational_acceleration(self, x, U, p, force=0):
        """``(z'', x'', y'')`` in the z-up frame as a CasADi vector (eq 4.11 form).

        ``r'' = (U1/m) R e3 - g e3 - Kt r'/m + force/m``, with ``R e3`` the
        third column of eq 3.1 (see the module docstring on frames).

        Parameters
        ----------
        x : casadi.SX
            State, shape ``(nx,)``; the angles (entries 0, 2, 4) [rad] and
            the velocities ``dz, dx, dy`` [m/s] (for the drag) are read.
        U : casadi.SX
            Applied wrench; only the total thrust ``U1`` [N] is read.
        p : casadi.SX or array_like
            Parameter vector, shape ``(np,)``.
        force : casadi.SX or array_like, shape (3,), optional
            Extra inertial-frame force ``(fx, fy, fz)`` [N] (the
            disturbance inputs); 0 for none.

        Returns
        -------
        casadi.SX
            Shape (3,), [m/s^2], in the order ``z, x, y`` of eq 3.25
            (``z`` up).

        Examples
        --------
        >>> import casadi as ca
        >>> m = QuadrotorModel()
        >>> U = m.hover_input()
        >>> a = m.translational_acceleration(m.hover_state(), U, m.params.to_vector(),
        ...                                  force=[0.0, 0.0, -1.3])   # 1.3 N down
        >>> ca.evalf(a).full().ravel().round(4).tolist()               # -1.3 N / 0.65 kg
        [-2.0, 0.0, 0.0]
        """
        P = self.param_dict(p)
        m = P["mass"]
        phi, theta, psi = x[0], x[2], x[4]
        sf, cf, st, ct, sp, cp = (ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta),
                                  ca.sin(psi), ca.cos(psi))
        f = ca.vertcat(force) if not isinstance(force, (int, float)) else ca.SX.zeros(3)
        im = 1 / m
        ddx = (U[0] * (cf * st * cp + sf * sp) - P["kt_x"] * x[9] + f[0]) * im
        ddy = (U[0] * (cf * st * sp - sf * cp) - P["kt_y"] * x[11] + f[1]) * im
        ddz = (U[0] * cf * ct - P["kt_z"] * x[7] + f[2]) * im - P["g"]
        return ca.vertcat(ddz, ddx, ddy)

    def dynamics(self, x, U, omega, p, d=None, u=None):
        """State derivative given the applied wrench ``U`` and rotor speeds ``omega``.

        Assembles :meth:`rotational_acceleration` and
        :meth:`translational_acceleration` in the state order of eq 3.25;
        at the voltage level the rotor-speed states follow the DC-motor law
        eq 3.24.  ``U, omega`` are normally the outputs of :meth:`actuate`.

        Parameters
        ----------
        x : casadi.SX
            State, shape ``(nx,)``.
        U : casadi.SX
            Applied wrench ``U1..U4`` [N, N, N, N m].
        omega : casadi.SX or array_like
            Rotor speeds ``Omega1..Omega4`` [rad/s] (they enter the
            gyroscopic term through ``Omega_r`` of eq 3.5).
        p : casadi.SX or array_like
            Parameter vector, shape ``(np,)``.
        d : casadi.SX or array_like, shape (6,), optional
            Disturbance: inertial force ``fx, fy, fz`` [N] and body torque
            ``tx, ty, tz`` [N m].  Default zero.
        u : casadi.SX, shape (4,), optional
            The raw input, only needed at the voltage level: the motor
            voltages [V] after :meth:`apply_input_limits`, which drive the
            rotor speeds.  Ignored otherwise.

        Returns
        -------
        casadi.SX
            ``xdot``, shape ``(nx,)``, in :attr:`state_names` order.

        Examples
        --------
        >>> import casadi as ca
        >>> import numpy as np
        >>> m = QuadrotorModel()
        >>> omega = np.full(4, m.params.hover_speed)
        >>> xdot = m.dynamics(m.hover_state(z=3.0), m.hover_input(), omega, m.params.to_vector())
        >>> float(np.abs(ca.evalf(xdot).full()).max())              # hover is an equilibrium
        0.0
        """
        if d is None:
            d = ca.SX.zeros(self.nd)
        if d.shape[0] == 6:   # force and torque only: no wind
            d = ca.vertcat(d, ca.SX.zeros(3))
        omega_r = self.omega_r(omega)
        force, torque = d[0:3], d[3:6]
        if self.aerodynamics:
            fa, ma = self.aerodynamic_wrench(x, omega, p, d[6:9])
            force = force + fa
            torque = torque + ma
        eta_dd = self.rotational_acceleration(x, U, omega_r, p, torque=torque)
        r_dd = self.translational_acceleration(x, U, p, force=force)
        xdot = ca.vertcat(x[1], eta_dd[0], x[3], eta_dd[1], x[5], eta_dd[2],
                          x[7], r_dd[0], x[9], r_dd[1], x[11], r_dd[2])
        return self._with_rotors(xdot, x, u, p)

    def _with_rotors(self, xdot, x, u, p):
        """``xdot`` followed by the rotor-speed states' derivative, where there are any."""
        if not self.rotor_states:
            return xdot
        P = self.param_dict(p)
        W = _rotors(x)
        if self.actuation == "voltage":
            r0, r1, r2, r3 = motor_coefficients_of(P)
            return ca.vertcat(xdot, -r0 - r1 * W - r2 * W**2 + r3 * u)  # eq 3.24
        # first-order motors, Omega' = (Omega_cmd - Omega) / tau_m, rate-limited
        cmd = self._rotor_command(u, p)[2]
        rate = ca.fmin(ca.fmax((cmd - W) / P["tau_m"], -P["omega_rate_max"]),
                       P["omega_rate_max"])
        return ca.vertcat(xdot, rate)

    def integrated_dynamics(self, s, U, omega, p, d=None, u=None):
        """The derivative of the integrated state (:attr:`integrated_state_names`).

        With ``attitude="euler"`` this is :meth:`dynamics`.  With
        ``attitude="quaternion"`` the attitude is the unit quaternion ``q``
        and the body rates ``w = (p, q, r)``: ``q' = q (x) (0, w) / 2 - 2
        (|q|^2 - 1) q`` (the second term pulls ``|q|`` back to 1, as RotorPy
        does), ``w'`` the rigid body of the exact form, and ``r'' = (U1/m) R
        e3 - g e3 - Kt r'/m + f/m`` with ``R = R(q)``: the same physics as
        the exact Euler-angle form, without its singularity at 90 degrees
        of pitch.

        Parameters
        ----------
        s : casadi.SX
            Integrated state, shape ``(n_integrated,)``.
        U, omega, p, d, u
            As in :meth:`dynamics`.

        Returns
        -------
        casadi.SX
            Shape ``(n_integrated,)``.
        """
        if self.attitude == "euler":
            return self.dynamics(s, U, omega, p, d, u=u)
        if d is None:
            d = ca.SX.zeros(self.nd)
        if d.shape[0] == 6:
            d = ca.vertcat(d, ca.SX.zeros(3))
        P = self.param_dict(p)
        q, w = s[0:4], s[4:7]
        R = rotation_from_quaternion(q)
        v = ca.vertcat(s[10], s[12], s[8])  # (dx, dy, dz)
        force, torque = d[0:3], d[3:6]
        if self.aerodynamics:
            fa, ma = self._aerodynamics(R, v, w, omega, P, d[6:9])
            force, torque = force + fa, torque + ma
        wdot = _body_acceleration(w, U, self.omega_r(omega), P, torque)
        qw, qx, qy, qz = q[0], q[1], q[2], q[3]
        qdot = 0.5 * ca.vertcat(-qx * w[0] - qy * w[1] - qz * w[2],
                                qw * w[0] + qy * w[2] - qz * w[1],
                                qw * w[1] + qz * w[0] - qx * w[2],
                                qw * w[2] + qx * w[1] - qy * w[0])
        qdot = qdot - 2 * (ca.sumsqr(q) - 1) * q
        im = 1 / P["mass"]
        a = (U[0] * R[:, 2] - ca.vertcat(P["kt_x"] * v[0], P["kt_y"] * v[1], P["kt_z"] * v[2])
             + force) * im - ca.vertcat(0, 0, P["g"])
        sdot = ca.vertcat(qdot, wdot, s[8], a[2], s[10], a[0], s[12], a[1])
        return self._with_rotors(sdot, s, u, p)

    def published_state(self, s):
        """The state of eq 3.25 (:attr:`state_names`) of an integrated state.

        The identity with ``attitude="euler"``.  With ``"quaternion"``: the
        ZYX Euler angles of ``R(q)`` (roll and yaw in ``(-pi, pi]``, pitch in
        ``[-pi/2, pi/2]``) and the Euler rates ``R_tau^-1 w`` (eq 3.2), which
        grow without bound as the pitch nears 90 degrees; the integrated
        state has no such point.

        Parameters
        ----------
        s : casadi.SX
            Integrated state, shape ``(n_integrated,)``.

        Returns
        -------
        casadi.SX
            Shape ``(nx,)``.  :meth:`to_published` does it for numbers.
        """
        if self.attitude == "euler":
            return s
        phi, theta, psi, dphi, dtheta, dpsi = _euler_state(*(s[i] for i in range(7)))
        n = s.shape[0]
        return ca.vertcat(phi, dphi, theta, dtheta, psi, dpsi, s[7:n])

    def integrated_state(self, x):
        """The integrated state of a state of eq 3.25 (the inverse of :meth:`published_state`).

        Parameters
        ----------
        x : casadi.SX
            State, shape ``(nx,)``.

        Returns
        -------
        casadi.SX
            Shape ``(n_integrated,)``.  :meth:`to_integrated` does it for
            numbers.
        """
        if self.attitude == "euler":
            return x
        q = quaternion_from_euler(x[0], x[2], x[4])
        w = _body_rates(x[0], x[2], x[1], x[3], x[5])
        n = x.shape[0]
        return ca.vertcat(*q, *w, x[6:n])

    def substitute_published(self, exprs, x, s):
        """``exprs`` with the integrated state ``s`` put in for the state symbols ``x``.

        :meth:`published_state` replaces ``x``, and the sines and cosines of
        the Euler angles that ``exprs`` evaluate (a law's tilt compensation,
        the rotation in a derived law) are read from the quaternion's
        rotation instead (``cos(phi) = R33 / cos(theta)``, ...), which the
        compiled loop evaluates without a transcendental function.  The
        identity of :func:`casadi.substitute` for an Euler-angle model.

        Parameters
        ----------
        exprs : list of casadi.SX
        x : casadi.SX
            Symbols of the states of eq 3.25, shape ``(nx,)``.
        s : casadi.SX
            The integrated state (an expression), shape ``(n_integrated,)``.

        Returns
        -------
        list of casadi.SX
        """
        if self.attitude == "euler":
            return ca.substitute(list(exprs), [x], [s])
        xp = self.published_state(s)
        r11, r21, r31, r32, r33, c, n = _rotation_entries(s[0], s[1], s[2], s[3])
        trig = {0: {ca.OP_COS: r33 / c, ca.OP_SIN: r32 / c},
                2: {ca.OP_COS: c / n, ca.OP_SIN: -r31 / n},
                4: {ca.OP_COS: r11 / c, ca.OP_SIN: r21 / c}}
        exprs = [ca.SX(e) for e in exprs]
        rest = [v for v in ca.symvar(ca.vertcat(*[ca.vec(e) for e in exprs]))
                if not ca.depends_on(v, x)]
        r = ca.vertcat(*rest) if rest else ca.SX(0, 1)
        fn = ca.Function("qc_published_law", [x, r], exprs)
        if calls_a_function(fn):
            # a law calling a Function (an MPC's QP solver): substituted as it is
            return ca.substitute(exprs, [x], [xp])
        return _evaluate_rewritten(fn, [xp, r], {(0, i): t for i, t in trig.items()})

    def tilt_within(self, s, cosines):
        """Whether an integrated state's roll and pitch are within bounds, given as
        the cosines of the bounds (``|phi| < b <=> cos(phi) > cos(b)`` for ``b`` in
        ``(0, pi]``; ``-inf`` for a bound that cannot bind): the tilt test of a
        quaternion model without an arctangent.

        Parameters
        ----------
        s : casadi.SX
            Integrated state (``attitude="quaternion"``).
        cosines : casadi.SX
            ``cos`` of the roll and the pitch bound, shape ``(2,)``.

        Returns
        -------
        casadi.SX
            1 where within.
        """
        # c = |q|^2 cos(theta) = hypot(n R32, n R33), so cos(phi) = r33 / c
        r11, r21, r31, r32, r33, c, n = _rotation_entries(s[0], s[1], s[2], s[3])
        return ca.logic_and(r33 > cosines[0] * c, c > cosines[1] * n)

    @cached_property
    def euler_model(self) -> "QuadrotorModel":
        """This model with ``attitude="euler"`` (itself if it is one): the same
        dynamics in the states of eq 3.25, the chart of the linearizations.

        Examples
        --------
        >>> m = QuadrotorModel()
        >>> m.attitude, m.euler_model.attitude, m.euler_model.euler_model is m.euler_model
        ('quaternion', 'euler', True)
        """
        if self.attitude == "euler":
            return self
        return QuadrotorModel(self.params, **dict(self.options(), attitude="euler"))

    def to_published(self, S) -> np.ndarray:
        """:meth:`published_state` of the rows of ``S``: ``(n, n_integrated) -> (n, nx)``.

        Parameters
        ----------
        S : array_like
            Integrated states, shape ``(n, n_integrated)`` or
            ``(n_integrated,)``.

        Returns
        -------
        numpy.ndarray
            ``S`` itself for an Euler-angle model.
        """
        def fill(rows, out):
            with np.errstate(invalid="ignore", divide="ignore"):
                e = _euler_state(*rows[:, 0:7].T)
            out[:, [0, 2, 4, 1, 3, 5]] = np.column_stack(e)
            out[:, 6:] = rows[:, 7:]

        return self._rows(S, self.nx, fill)

    def _rows(self, A, width, fill):
        """``fill(rows, out)`` on the rows of ``A`` into ``(n, width)``; ``A`` itself
        (as floats) for an Euler-angle model, one row for one row."""
        A = np.asarray(A, dtype=float)
        if self.attitude == "euler":
            return A
        rows = np.atleast_2d(A)
        out = np.empty((len(rows), width))
        fill(rows, out)
        return out if A.ndim == 2 else out[0]

    def to_integrated(self, X) -> np.ndarray:
        """:meth:`integrated_state` of the rows of ``X``: ``(n, nx) -> (n, n_integrated)``.

        Parameters
        ----------
        X : array_like
            States of eq 3.25, shape ``(n, nx)`` or ``(nx,)``.

        Returns
        -------
        numpy.ndarray
            ``X`` itself for an Euler-angle model.
        """
        def fill(rows, out):
            out[:, 0:4] = np.column_stack(quaternion_from_euler(rows[:, 0], rows[:, 2],
                                                                rows[:, 4]))
            out[:, 4:7] = np.column_stack(_body_rates(*rows[:, [0, 2, 1, 3, 5]].T))
            out[:, 7:] = rows[:, 6:]

        return self._rows(X, self.n_integrated, fill)

    # -- numeric helpers ----------------------------------------------------
    def _pvec(self, params):
        if params is None:
            return self.params.to_vector()
        if isinstance(params, QuadrotorParams):
            return params.to_vector()
        v = np.asarray(params, dtype=float).ravel()
        if v.size != self.np:
            raise ValueError(f"params must have {self.np} entries ({', '.join(PARAM_NAMES)}), "
                             f"got {v.size}")
        if np.isnan(v).any():  # inf is a legitimate omega_max
            i = int(np.argmax(np.isnan(v)))
            raise ValueError(f"params must not be NaN; params[{i}] ({PARAM_NAMES[i]}) is NaN")
        return v

    def hover_state(self, z: float = 0.0, params: QuadrotorParams | None = None) -> np.ndarray:
        """Hover state at altitude ``z`` (rotor speeds at hover for the voltage level).

        Parameters
        ----------
        z : float
            Altitude [m].
        params : QuadrotorParams, optional
            Defaults to the model's nominal parameters.

        Returns
        -------
        numpy.ndarray
            Shape ``(nx,)``.

        Examples
        --------
        >>> QuadrotorModel(actuation="voltage").hover_state().shape
        (16,)
        """
        x = np.zeros(self.nx)
        x[6] = _real(z, "z")
        if params is not None and not isinstance(params, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
        if self.actuation == "voltage":
            x[12:16] = (params or self.params).hover_speed
        elif self.motor_lag:
            pp = params or self.params
            x[12:16] = self.rotor_speeds([pp.mass * pp.g, 0, 0, 0], pp.to_vector())
        return x

    def hover_input(self, params: QuadrotorParams | None = None) -> np.ndarray:
        """Input that holds hover, in this model's actuation units.

        Parameters
        ----------
        params : QuadrotorParams, optional
            Defaults to the model's nominal parameters.

        Returns
        -------
        numpy.ndarray
            Shape ``(4,)``.

        Examples
        --------
        >>> QuadrotorModel().hover_input().round(4).tolist()
        [6.3765, 0.0, 0.0, 0.0]
        """
        p = params or self.params
        wh = p.hover_speed
        if self.actuation == "wrench":
            return np.array([p.mass * p.g, 0.0, 0.0, 0.0])
        if self.actuation == "rotor_speed":
            return np.full(4, wh)
        r0, r1, r2, r3 = p.motor_coefficients
        return np.full(4, (r0 + r1 * wh + r2 * wh**2) / r3)

    def rhs(self, x, u, params=None, d=None) -> np.ndarray:
        """Numeric state derivative ``f(x, u, p, d)``.

        Parameters
        ----------
        x : array_like, shape (nx,), or dict
            State (a dict state name -> value sets those, the rest zero).
        u : array_like, shape (4,), or dict
            Input in this model's actuation units (or a dict input name ->
            value).
        params : QuadrotorParams or array_like, optional
        d : array_like, shape (9,) or (6,), or dict, optional
            Disturbance force [N], torque [N m] and wind velocity [m/s]
            (:data:`DISTURBANCE_NAMES`; six entries: no wind).

        Returns
        -------
        numpy.ndarray
            Shape ``(nx,)``.

        Raises
        ------
        ValueError
            A vector of the wrong length, an unknown name or a non-finite
            entry (the message names the argument and the expected length).

        Examples
        --------
        >>> m = QuadrotorModel()
        >>> float(m.rhs(m.hover_state(), [0, 0, 0, 0])[7])   # free fall
        -9.81
        """
        if x is None or u is None:
            raise TypeError(f"rhs needs x ({self.nx} entries) and u (4 entries), got "
                            f"{'x' if x is None else 'u'}=None")
        xv = _named_vector(x, np.zeros(self.nx), self.state_names, "x")
        uv = _named_vector(u, np.zeros(4), self.input_names, "u")
        if d is not None and not isinstance(d, Mapping) and np.size(d) == 6:
            d = np.r_[np.asarray(d, dtype=float).ravel(), 0.0, 0.0, 0.0]  # no wind
        dv = _named_vector(d, np.zeros(self.nd), DISTURBANCE_NAMES, "d")
        return np.asarray(self.f(xv, uv, self._pvec(params), dv)).ravel()

    def as_iosystem(self, params=None, **kw):
        """This model as a python-control ``NonlinearIOSystem``.

        The same as :func:`as_iosystem` ``(self, params, **kw)`` (needs the
        ``control`` package).

        Parameters
        ----------
        params : QuadrotorParams, mapping or array_like, optional
            Default parameter values of the system (the model's nominal ones
            by default); python-control's ``params`` override them per call.
        **kw
            Passed to :func:`as_iosystem`: ``disturbances``, ``outputs``,
            ``name`` and keywords of :func:`control.nlsys`.

        Returns
        -------
        control.NonlinearIOSystem
            States :attr:`state_names`, inputs :attr:`input_names` (plus
            the disturbances if asked for).

        Examples
        --------
        >>> sys = QuadrotorModel().as_iosystem(outputs=["z"])
        >>> sys.nstates, sys.input_labels, sys.output_labels
        (12, ['U1', 'U2', 'U3', 'U4'], ['z'])
        """
        return as_iosystem(self, params=params, **kw)

    def options(self) -> dict:
        """The constructor's arguments other than ``params``.

        ``QuadrotorModel(model.params, **model.options())`` builds a model
        with the same expressions and parameters.

        Returns
        -------
        dict
            ``actuation``, ``fidelity``, ``ideal_actuators``, ``allocation``,
            ``layout``, ``aerodynamics``, ``motor_lag``.

        Examples
        --------
        >>> QuadrotorModel(actuation="voltage").options()["actuation"]
        'voltage'
        """
        return {"actuation": self.actuation, "fidelity": self.fidelity,
                "ideal_actuators": self.ideal_actuators, "allocation": self.allocation,
                "layout": self.layout, "aerodynamics": self.aerodynamics,
                "motor_lag": self.motor_lag, "attitude": self.attitude}

    def structure_key(self) -> tuple:
        """What changes the model's expressions (its :meth:`options`; not its parameters).

        Compiled closed loops are cached by it (with the controller's and
        the scenario's keys): two models with equal keys build the same
        expressions for any parameters.

        Returns
        -------
        tuple
            Hashable.

        Examples
        --------
        >>> QuadrotorModel().structure_key() == QuadrotorModel(QuadrotorParams(mass=0.5)).structure_key()
        True
        >>> QuadrotorModel().structure_key() == QuadrotorModel(fidelity="thesis").structure_key()
        False
        """
        opts = dict(self.options(), layout=self.layout.key())
        return ("QuadrotorModel", self.nx) + tuple(sorted(opts.items()))

    def __repr__(self):
        ideal = ", ideal_actuators=True" if self.ideal_actuators else ""
        ideal += ", allocation='priority'" if self.allocation == "priority" else ""
        ideal += f", layout={self.layout.name!r}" if self.layout != RotorLayout.plus() else ""
        ideal += ", aerodynamics=True" if self.aerodynamics else ""
        ideal += f", motor_lag=True (tau_m={self.params.tau_m:g} s)" if self.motor_lag else ""
        ideal += f", attitude={self.attitude!r}" if self.fidelity == "exact" else ""
        return (f"QuadrotorModel(actuation={self.actuation!r}, fidelity={self.fidelity!r}{ideal}, "
                f"mass={self.params.mass:g} kg, states={self.nx}, inputs={list(self.input_names)})")

    def _repr_html_(self):
        return "<pre>" + repr(self) + "</pre>"


def _param_vector(model: QuadrotorModel, params) -> np.ndarray:
    """Parameter vector of a ``params`` argument: ``None`` (nominal), a
    :class:`QuadrotorParams`, a mapping name -> value (overriding the
    nominal ones) or an array in :data:`PARAM_NAMES` order."""
    if params is None:
        return model.params.to_vector()
    if isinstance(params, QuadrotorParams):
        return params.to_vector()
    if isinstance(params, Mapping):
        unknown = sorted(set(params) - set(PARAM_NAMES))
        if unknown:
            raise ValueError(f"params: unknown parameter(s) {unknown}; parameters are "
                             f"{list(PARAM_NAMES)}")
        return model.params.replace(**params).to_vector()
    try:
        v = np.asarray(params, dtype=float).ravel()
    except (TypeError, ValueError):
        raise TypeError(f"params must be a QuadrotorParams, a mapping or an array of "
                        f"{model.np} numbers, got {params!r}") from None
    if v.size != model.np:
        raise ValueError(f"params must have {model.np} entries, got {v.size}")
    QuadrotorParams.from_vector(v)  # validates the values
    return v


def as_iosystem(model, params=None, *, disturbances: bool = False, outputs=None, name=None,
                **kw):
    """The nonlinear model as a python-control ``NonlinearIOSystem``.

    The update function evaluates the model's CasADi Function ``f``; the
    plant parameters are python-control ``params`` (a dict keyed by
    :data:`~quadctl.params.PARAM_NAMES`), so
    ``control.input_output_response(sys, ..., params={"mass": 0.55})``
    simulates another mass without rebuilding anything.

    Parameters
    ----------
    model : QuadrotorModel
    params : QuadrotorParams, mapping or array_like, optional
        Default parameter values (the model's nominal ones by default).
    disturbances : bool
        Add the disturbance inputs ``fx, fy, fz, tx, ty, tz`` after the
        actuation inputs (zero when ``False``).
    outputs : sequence of str, optional
        State names to output.  Default: all states.
    name : str, optional
        System name (default ``"quadrotor"``).
    **kw
        Passed to :func:`control.nlsys`.

    Returns
    -------
    control.NonlinearIOSystem
        States ``model.state_names``, inputs ``model.input_names`` (plus
        disturbances), outputs the selected states, ``params`` the
        parameter dict.

    Examples
    --------
    >>> import numpy as np, control as ct
    >>> m = QuadrotorModel()
    >>> sys = as_iosystem(m)
    >>> sys.state_labels[:3], sys.input_labels
    (['phi', 'dphi', 'theta'], ['U1', 'U2', 'U3', 'U4'])
    >>> lin = ct.linearize(sys, m.hover_state(), m.hover_input())
    >>> round(float(lin.B[7, 0]), 4)                   # z'' = U1 / m
    1.5385
    """
    if not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
    pvec = _param_vector(model, params)
    if not isinstance(disturbances, bool):
        raise TypeError(f"disturbances must be a bool, got {disturbances!r}")
    names = list(model.state_names)
    out = names if outputs is None else ([outputs] if isinstance(outputs, str) else list(outputs))
    for o in out:
        if o not in names:
            raise ValueError(f"outputs: unknown state {o!r}; states are {names}")
    idx = [names.index(o) for o in out]
    from ._iosys import nlsys

    nu, nd = model.nu, model.nd
    x = ca.SX.sym("x", model.nx)
    u = ca.SX.sym("u", nu + (nd if disturbances else 0))
    p = ca.SX.sym("p", model.np)
    d = u[nu:] if disturbances else ca.DM.zeros(nd)
    g = ca.Function("qc_model_io", [x, u, p], [model.f(x, u[:nu], p, d), x[idx]])
    inputs = list(model.input_names) + (list(model.disturbance_names) if disturbances else [])
    return nlsys(g, states=names, inputs=inputs, outputs=out, params=[(PARAM_NAMES, pvec)],
                 name=name or "quadrotor", **kw)
