"""Control laws derived from the model: the shared toolkit and its base class.

Sliding mode, backstepping and any law of the same family are built the same
way.  For each controlled channel ``y`` (roll ``phi`` -> ``U2``, pitch
``theta`` -> ``U3``, yaw ``psi`` -> ``U4``, altitude ``z`` -> ``U1``, from the
channel table :mod:`quadctl.channels`):

1. **The affine split.**  ``y''`` is taken from the model's own symbolic
   expressions (:meth:`~quadctl.model.QuadrotorModel.rotational_acceleration`,
   :meth:`~quadctl.model.QuadrotorModel.translational_acceleration`) and split
   into ``y'' = f(x) + g(x) w`` with ``g = d y''/dw`` (``ca.jacobian``) and
   ``f = y''|_{w=0}``, after checking that ``d^2 y''/dw^2`` is identically
   zero (structurally, else numerically at random points); a ``ValueError``
   names the channel otherwise (:func:`channel_dynamics`).  ``w`` is the
   wrench in channel order, ``(U2, U3, U4, U1)``.
2. **Time derivatives along the flow.**  ``d/dt e(x, R) = (de/dx) x' +
   sum_k (de/dR_k) R_{k+1}`` by forward-mode AD (``ca.jtimes``), with the
   reference columns treated as functions of time whose derivative is the
   next column (:func:`time_derivative`); ``x'`` is the plant driven by the
   law (:func:`plant_flow`, through the model's
   :meth:`~quadctl.model.QuadrotorModel.adapt_command`).
3. **The rotor-speed fixed point.**  At the wrench level ``y''`` depends on
   the command also through ``Omega_r = -O1 + O2 - O3 + O4`` (eq 3.5) in the
   gyroscopic term, so it is not affine in ``U``.  ``f`` and ``g`` are derived
   with ``Omega_r`` as a free symbol and the loop is closed *symbolically* by
   a fixed-point iteration: ``U0`` with ``Omega_r = 0``, then ``Omega_r`` from
   the rotor speeds ``U0`` implies (the model's own actuator map, so clipping
   or ideal actuators are respected), then ``U1``, ...
   (``omega_r_iterations``, default 2; :func:`close_omega_r`).  The map's
   contraction factor is about ``Jr |theta'| / (4 l Kf Omega)`` (about 0.01
   per rad/s of body rate for Table 3.1), so two iterations leave a residual
   far below the RK4 error.  At the voltage level the rotor speeds are states
   and are simply measured.
4. **The guards.**  The altitude gain ``g_z = cos(phi) cos(theta) / m``
   vanishes at 90 degrees of tilt; it is bounded below by ``tilt_guard``
   (default 0.2) times its hover value (:func:`guard_altitude`): inactive
   below 78.5 degrees of combined tilt, it keeps ``U1`` finite beyond 90.
5. **What the rotors can deliver** (``saturation="priority"``, optional;
   default ``None``, the law as derived).  A law derived from ``y'' = f +
   g w`` asks for whatever wrench its error needs; the rotors give
   ``Omega_i^2`` in ``[omega_min^2, omega_max^2]`` only.  Past that, clipping
   each rotor spends the limited range on the collective thrust a tilted
   vehicle asks for (``U1 = m (g + v_z) / (cos phi cos theta)``: more than
   twice the weight, all a thrust-to-weight ratio of 2 gives, once ``cos phi
   cos theta < 1/2``, 45 degrees of roll and pitch together) and leaves no
   torque to level it: the vehicle falls tilted.  With
   ``saturation="priority"`` the law hands on only a wrench the rotors can
   deliver, made feasible with attitude priority
   (:func:`~quadctl.model.priority_rotor_squares`): the torques are kept
   (scaled down together only if their spread alone exceeds the rotors'
   range) and the collective thrust is moved into what remains.  Levelling
   first is what makes thrust useful again: thrust lifts by ``cos phi cos
   theta``.  The limits are those of the parameters the law believes
   (``omega_min``, ``omega_max``), symbols like every parameter; a wrench
   the rotors can deliver is passed on unchanged, so with unlimited rotors
   (``omega_max = inf``), or wherever nothing saturates, the law *is* the
   plain law.  It acts in :meth:`DerivedLaw.solve_wrench`, inside the
   ``Omega_r`` fixed point: the wrench-level laws command the feasible wrench,
   and the voltage-level backstepping tracks it (its virtual wrench
   ``v_(2,4)``), so its last step no longer drives every rotor to its limit
   after a wrench no rotor can give.

:class:`DerivedLaw` holds all of this; a law subclasses it and implements
only :meth:`DerivedLaw.derive` (its law in terms of the split), and gets
:meth:`~DerivedLaw.law`, :meth:`~DerivedLaw.expression`,
:meth:`~quadctl.controllers.base.Controller.latex`,
:meth:`~DerivedLaw.function`, :meth:`~DerivedLaw.describe`,
:meth:`~DerivedLaw.evaluate` and :meth:`~DerivedLaw.lyapunov` from it.

Examples
--------
>>> import casadi as ca
>>> from quadctl import QuadrotorModel
>>> m = QuadrotorModel(fidelity="thesis")       # eq 3.32: Euler rates as body rates
>>> F, G, Or = channel_dynamics(m, m.x, m.p)
>>> G.shape, str(G[0, 0])                # d phi''/d U2 = l / Ixx
((4, 4), '(p_4/p_1)')
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np

from .._validate import is_int, is_real
from ..channels import ANGLE_CHANNELS, ATTITUDE_ALTITUDE, POSITION_CHANNELS, Channel
from ..channels import channel as _channel
from ..channels import channels as _channels
from ..params import PARAM_NAMES, QuadrotorParams
from .base import REF_CHANNELS, Controller, ControlLaw, RefView

__all__ = [
    "DerivedLaw", "LyapunovTrace", "LAW_CHANNELS",
    "channel_dynamics", "is_identically_zero", "time_derivative", "guard_altitude",
    "solve_channels", "to_wrench", "to_channels", "omega_r_of", "close_omega_r",
    "plant_flow", "reference_matrix", "reference_row", "named_symbols", "state_samples",
    "reference_samples", "evaluate_samples", "params_vector", "feasible_wrench", "SATURATIONS",
]

SATURATIONS = (None, "priority")
"""Values of a derived law's ``saturation`` option: the law as derived, or the
wrench made feasible for the rotors with attitude priority (module docstring)."""

LAW_CHANNELS: tuple[Channel, ...] = _channels(ATTITUDE_ALTITUDE)
"""The channels a derived law controls by default (roll, pitch, yaw, altitude),
in the order of every per-channel vector (``f``, the rows of ``g``, ``w``)."""

_PARAM_LABEL = {"mass": "m", "arm_length": "l"}


# =============================================================================
# symbols and references
# =============================================================================
def named_symbols(model, gains_type) -> dict:
    """Readable symbols a derived law is printed in.

    Parameters
    ----------
    model : QuadrotorModel
        Gives the state and input names.
    gains_type : type
        The law's :class:`~quadctl.controllers.base.Gains` subclass.

    Returns
    -------
    dict
        ``"x"`` (states ``phi, dphi, ...``), ``"R"`` (the 6 x 5 reference
        matrix ``phi_d, dphi_d, ddphi_d, dddphi_d, ...``, rows
        :data:`~quadctl.controllers.base.REF_CHANNELS`), ``"k"`` (gains),
        ``"p"`` (parameters ``m, Ixx, ..., l, ...``), ``"Omega_r"`` and
        ``"u"`` (the model's inputs, ``U1..`` or ``v1..``).

    Examples
    --------
    >>> from quadctl import QuadrotorModel, PIDGains
    >>> S = named_symbols(QuadrotorModel(), PIDGains)
    >>> str(S["x"][1]), str(S["R"][0, 2]), str(S["p"][0])
    ('dphi', 'ddphi_d', 'm')
    """
    x = ca.vertcat(*[ca.SX.sym(n) for n in model.state_names])
    cols = []
    for k in range(RefView.ORDERS):
        cols.append(ca.vertcat(*[ca.SX.sym("d" * k + f"{c}_d") for c in REF_CHANNELS]))
    R = ca.horzcat(*cols)
    k = ca.vertcat(*[ca.SX.sym(n) for n in gains_type.names()])
    p = ca.vertcat(*[ca.SX.sym(_PARAM_LABEL.get(n, n)) for n in PARAM_NAMES])
    u = ca.vertcat(*[ca.SX.sym(n) for n in model.input_names])
    return {"x": x, "R": R, "k": k, "p": p, "Omega_r": ca.SX.sym("Omega_r"), "u": u}


def reference_matrix(ref: RefView):
    """The 6 x 5 reference matrix a law sees (values and derivatives).

    Parameters
    ----------
    ref : RefView
        The reference handed to :meth:`~quadctl.controllers.base.Controller.law`.

    Returns
    -------
    casadi.SX
        Rows :data:`~quadctl.controllers.base.REF_CHANNELS`, columns the
        derivative orders 0..4.

    Examples
    --------
    >>> import casadi as ca
    >>> reference_matrix(RefView(ca.SX.sym("R", 6, RefView.ORDERS))).shape
    (6, 5)
    """
    return ca.densify(ca.vertcat(*[ca.horzcat(*[ref(c, o) for o in range(RefView.ORDERS)])
                                   for c in REF_CHANNELS]))


def reference_row(channel) -> int:
    """Row of a channel in the reference matrix.

    Parameters
    ----------
    channel : str or Channel

    Returns
    -------
    int

    Examples
    --------
    >>> reference_row("altitude")
    3
    """
    return REF_CHANNELS.index(_channel(channel).state)


# =============================================================================
# the affine split
# =============================================================================
def _random_points(model, n, rng):
    """Random (x, p) points around hover for numeric identity checks."""
    p0 = model.params.to_vector()
    xs, ps = [], []
    for _ in range(n):
        x = model.hover_state(z=3.0)
        x[:12] += rng.uniform(-1.0, 1.0, 12)
        if model.nx == 16:
            x[12:16] *= rng.uniform(0.6, 1.4, 4)
        p = p0.copy()
        fin = np.isfinite(p)
        p[fin] = p[fin] * rng.uniform(0.8, 1.2, fin.sum())
        xs.append(x)
        ps.append(p)
    return xs, ps


def is_identically_zero(H, args, model) -> bool:
    """Whether an expression is identically zero.

    Structurally, after simplification, or numerically at random points
    around hover (16 points, a fixed seed).

    Parameters
    ----------
    H : casadi.SX
        The expression (e.g. a Hessian with respect to the input).
    args : list of casadi.SX
        Its symbols: ``[x, p, *rest]`` (the state and parameter vectors
        first; the rest are sampled in ``[-11, 11]``).
    model : QuadrotorModel
        Gives the sampling points of ``x`` and ``p``.

    Returns
    -------
    bool

    Examples
    --------
    >>> from quadctl import QuadrotorModel
    >>> m = QuadrotorModel()
    >>> is_identically_zero(ca.sin(m.x[0]) ** 2 + ca.cos(m.x[0]) ** 2 - 1, [m.x, m.p], m)
    True
    """
    if H.nnz() == 0:
        return True
    Hs = ca.simplify(H)
    if all(Hs[i].is_zero() for i in range(Hs.numel())):
        return True
    f = ca.Function("hessian_check", list(args), [H])
    rng = np.random.default_rng(12345)
    xs, ps = _random_points(model, 16, rng)
    scale = 1.0
    for x, p in zip(xs, ps):
        rest = [rng.uniform(-1.0, 1.0, a.shape[0]) * (1.0 + 10.0 * rng.random())
                for a in args[2:]]
        val = np.abs(np.asarray(f(x, p, *rest))).max()
        if not np.isfinite(val) or val > 1e-9 * scale:
            return False
    return True


def channel_dynamics(model, x, p, omega_r=None, channels=LAW_CHANNELS):
    """The affine split ``y'' = F + G w`` of the controlled channels.

    Derived from the model with ``ca.jacobian``; ``Omega_r`` is a free symbol
    (returned) unless given.

    Parameters
    ----------
    model : QuadrotorModel
        The design model.
    x, p : casadi.SX
        State and parameter symbols.
    omega_r : casadi.SX, optional
        Expression to use for ``Omega_r`` (default: a new symbol).
    channels : sequence of Channel
        Controlled channels (default :data:`LAW_CHANNELS`); ``w`` holds their
        inputs (``Channel.input``) in the same order.

    Returns
    -------
    F : casadi.SX
        Shape ``(n,)``, ``y''`` at ``w = 0``.
    G : casadi.SX
        Shape ``(n, n)``; rows the channels, columns their inputs.
    Or : casadi.SX
        The ``Omega_r`` symbol (or expression) ``F`` and ``G`` depend on.

    Raises
    ------
    ValueError
        If ``y''`` is not affine in the wrench, or a channel is not actuated
        by its input; the message names the channel.

    Examples
    --------
    >>> from quadctl import QuadrotorModel
    >>> m = QuadrotorModel(fidelity="thesis")
    >>> F, G, Or = channel_dynamics(m, m.x, m.p)
    >>> bool(G[1, 0].is_zero()), str(Or)
    (True, 'Omega_r')
    """
    channels = _channels(channels)
    W = ca.SX.sym("U", 4)
    Or = ca.SX.sym("Omega_r") if omega_r is None else omega_r
    rot = model.rotational_acceleration(x, W, Or, p)
    tr = model.translational_acceleration(x, W, p)
    acc = {c: rot[i] for i, c in enumerate(ANGLE_CHANNELS)}
    acc.update({c: tr[i] for i, c in enumerate(POSITION_CHANNELS)})
    ydd = ca.vertcat(*[acc[c.name] for c in channels])
    J = ca.jacobian(ydd, W)
    for i, c in enumerate(channels):
        H = ca.jacobian(J[i, :], W)
        if not is_identically_zero(H, [x, p, W, Or], model):
            raise ValueError(
                f"the {c.name} channel is not control-affine in this model: d^2 {c.state}''/dU^2 "
                f"is not identically zero, so u = g^-1 (v - f) does not exist; "
                f"derived laws (sliding mode, backstepping, ...) need y'' = f(x) + g(x) U")
    G = ca.horzcat(*[J[:, c.input_index] for c in channels])
    for i, c in enumerate(channels):
        if ca.simplify(G[i, i]).is_zero():
            raise ValueError(f"the {c.name} channel is not actuated by {c.input} in this "
                             f"model (d {c.state}''/d {c.input} = 0)")
    F = ca.substitute(ydd, W, ca.SX.zeros(4))
    return F, G, Or


def guard_altitude(G, x, tilt_guard, channels=LAW_CHANNELS):
    """``G`` with its altitude gain bounded below by ``tilt_guard`` times its
    hover value (the tilt guard of the module docstring).

    Parameters
    ----------
    G : casadi.SX
        Input matrix of :func:`channel_dynamics`.
    x : casadi.SX
        State symbol (the hover value is ``G`` at ``x = 0``).
    tilt_guard : float
        In ``(0, 1]``.
    channels : sequence of Channel
        The rows of ``G``; without altitude ``G`` is returned unchanged.

    Returns
    -------
    casadi.SX

    Examples
    --------
    >>> from quadctl import QuadrotorModel
    >>> m = QuadrotorModel()
    >>> G = guard_altitude(channel_dynamics(m, m.x, m.p)[1], m.x, 0.2)
    >>> "fmax" in str(G[3, 3])
    True
    """
    names = [c.name for c in _channels(channels)]
    if "altitude" not in names:
        return G
    i = names.index("altitude")
    Gs = ca.SX(G)
    g = G[i, i]
    g0 = ca.substitute(g, x, ca.SX.zeros(x.shape[0]))
    Gs[i, i] = ca.fmax(g, tilt_guard * g0)
    return Gs


def _is_diagonal(G):
    n = G.shape[0]
    return all(ca.simplify(G[i, j]).is_zero() for i in range(n) for j in range(n) if i != j)


def solve_channels(G, rhs):
    """``G w = rhs`` for the channel wrench ``w``: per channel where ``G`` is
    diagonal (the thesis fidelity), ``ca.solve`` otherwise.

    Parameters
    ----------
    G : casadi.SX
        Square input matrix.
    rhs : casadi.SX
        Right-hand side, one entry per channel.

    Returns
    -------
    casadi.SX

    Examples
    --------
    >>> str(solve_channels(ca.diag(ca.SX.sym("g", 2)), ca.SX.sym("r", 2))[1])
    '(r_1/g_1)'
    """
    n = G.shape[0]
    if _is_diagonal(G):
        return ca.vertcat(*[rhs[i] / G[i, i] for i in range(n)])
    return ca.solve(G, rhs)


def to_wrench(w, channels=LAW_CHANNELS):
    """Channel order (``U2, U3, U4, U1``) -> wrench order ``(U1, U2, U3, U4)``.

    Parameters
    ----------
    w : casadi.SX
        One entry per channel of ``channels``.
    channels : sequence of Channel
        Four channels with distinct inputs.

    Returns
    -------
    casadi.SX

    Examples
    --------
    >>> str(to_wrench(ca.SX.sym("w", 4)).T)
    '[[w_3, w_0, w_1, w_2]]'
    """
    channels = _channels(channels)
    out = [None] * 4
    for i, c in enumerate(channels):
        out[c.input_index] = w[i]
    if any(v is None for v in out):
        raise ValueError(f"channels {[c.name for c in channels]} do not drive all four inputs")
    return ca.vertcat(*out)


def to_channels(U, channels=LAW_CHANNELS):
    """Wrench order ``(U1, U2, U3, U4)`` -> channel order (``U2, U3, U4, U1``).

    Parameters
    ----------
    U : casadi.SX
        The wrench.
    channels : sequence of Channel

    Returns
    -------
    casadi.SX

    Examples
    --------
    >>> str(to_channels(ca.SX.sym("U", 4)).T)
    '[[U_1, U_2, U_3, U_0]]'
    """
    return ca.vertcat(*[U[c.input_index] for c in _channels(channels)])


# =============================================================================
# what the rotors can deliver
# =============================================================================
def feasible_wrench(model, U, p):
    """The wrench the rotors can deliver, by attitude priority.

    ``U`` itself where its squared rotor speeds (eq 3.27) are within
    ``[omega_min^2, omega_max^2]`` of the parameters ``p``; otherwise the
    wrench of :func:`~quadctl.model.priority_rotor_squares` (torques kept,
    collective thrust moved into range, rotor squares clipped against
    rounding).  With ``omega_max = inf`` and ``omega_min = 0`` only a wrench
    that needs a negative ``Omega^2`` changes.

    Parameters
    ----------
    model : QuadrotorModel
        Gives the parameter layout.
    U : casadi.SX
        Wrench ``(U1..U4)``.
    p : casadi.SX
        Parameters (their ``Kf``, ``Km``, ``omega_min``, ``omega_max``).

    Returns
    -------
    casadi.SX

    Examples
    --------
    >>> import numpy as np
    >>> from quadctl import QuadrotorModel, QuadrotorParams
    >>> m = QuadrotorModel()
    >>> f = ca.Function("f", [m.u, m.p], [feasible_wrench(m, m.u, m.p)])
    >>> p = QuadrotorParams(omega_max=319.0).to_vector()
    >>> np.asarray(f([6.3765, 0.0, 0.0, 0.0], p)).ravel().tolist()    # feasible: unchanged
    [6.3765, 0.0, 0.0, 0.0]
    >>> U = np.asarray(f([20.0, 0.1, 0.0, 0.0], p)).ravel()             # 20 N: too much
    >>> round(float(U[0]), 2), round(float(U[1]), 6)                   # thrust cut, torque kept
    (12.54, 0.1)
    """
    from ..model import priority_wrench

    P = model.param_dict(p)
    return priority_wrench(U, P["Kf"], P["Km"], P["omega_min"], P["omega_max"], model.layout)


# =============================================================================
# the rotor-speed fixed point and the plant flow
# =============================================================================
def omega_r_of(model, x, U, p):
    """``Omega_r`` implied by a wrench command (measured, at the voltage level).

    Parameters
    ----------
    model : QuadrotorModel
    x : casadi.SX
        State (the rotor speeds are read at the voltage level).
    U : casadi.SX or None
        Wrench command (ignored at the voltage level).
    p : casadi.SX
        Parameters.

    Returns
    -------
    casadi.SX
        ``-Omega1 + Omega2 - Omega3 + Omega4`` [rad/s] (eq 3.5).

    Examples
    --------
    >>> from quadctl import QuadrotorModel
    >>> m = QuadrotorModel()
    >>> f = ca.Function("Or", [m.x, m.u, m.p], [omega_r_of(m, m.x, m.u, m.p)])
    >>> float(f(m.hover_state(), m.hover_input(), m.params.to_vector()))   # hover: no spin
    0.0
    """
    if model.rotor_states:
        omega = model.actuate(x, ca.SX.zeros(4), p)[1]
    elif model.actuation == "wrench":
        omega = model.actuate(x, U, p)[1]
    else:
        omega = model.rotor_speeds(U, p)
    return model.omega_r(omega)


def close_omega_r(model, x, p, wrench_of_or, iterations):
    """Evaluate ``Omega_r`` consistently with the command (the fixed point).

    Parameters
    ----------
    model : QuadrotorModel
    x, p : casadi.SX
    wrench_of_or : callable
        ``Omega_r`` expression -> wrench ``(U1..U4)``.
    iterations : int
        Fixed-point iterations (0: ``Omega_r = 0``); the voltage level
        measures ``Omega_r`` instead.

    Returns
    -------
    casadi.SX
        The wrench.

    Examples
    --------
    >>> from quadctl import QuadrotorModel
    >>> m = QuadrotorModel()
    >>> U = close_omega_r(m, m.x, m.p, lambda o: ca.vertcat(m.p[0] * m.p[8], o, 0, 0), 1)
    >>> U.shape
    (4, 1)
    """
    if model.rotor_states:
        return wrench_of_or(omega_r_of(model, x, None, p))
    U = wrench_of_or(ca.SX(0.0))
    for _ in range(iterations):
        U = wrench_of_or(omega_r_of(model, x, U, p))
    return U


def plant_flow(model, x, u, p, output):
    """``x'`` of the plant driven by a command ``u`` at level ``output`` (no disturbance).

    Parameters
    ----------
    model : QuadrotorModel
    x : casadi.SX
        State.
    u : casadi.SX
        The command (a law's output).
    p : casadi.SX
        Plant parameters.
    output : {"wrench", "rotor_speed", "voltage"}
        The command's level; adapted by
        :meth:`~quadctl.model.QuadrotorModel.adapt_command`.

    Returns
    -------
    casadi.SX
        Shape ``(nx,)``.

    Examples
    --------
    >>> from quadctl import QuadrotorModel
    >>> m = QuadrotorModel()
    >>> plant_flow(m, m.x, m.u, m.p, "wrench").shape
    (12, 1)
    """
    um = model.adapt_command(u, output, p)
    U, omega, _ = model.actuate(x, um, p)
    return model.dynamics(x, U, omega, p, None, u=um)


def time_derivative(expr, x, xdot, R):
    """Total time derivative of ``expr(x, R)`` along ``x' = xdot`` (AD).

    The reference columns are functions of time whose derivative is the
    next column: ``d/dt R[:, k] = R[:, k + 1]``.

    Parameters
    ----------
    expr : casadi.SX
    x : casadi.SX
        State symbol.
    xdot : casadi.SX
        The flow (e.g. :func:`plant_flow`).
    R : casadi.SX
        Reference matrix symbol (channels x orders).

    Returns
    -------
    casadi.SX

    Raises
    ------
    ValueError
        If ``expr`` depends on the last reference column (its derivative is
        not available).

    Examples
    --------
    >>> x, R = ca.SX.sym("x", 2), ca.SX.sym("R", 1, 3)
    >>> str(time_derivative(R[0, 0] - x[0], x, ca.vertcat(x[1], 0), R))
    '(R_1-x_1)'
    """
    d = ca.jtimes(expr, x, xdot)
    last = R.shape[1] - 1
    for o in range(last):
        d = d + ca.jtimes(expr, R[:, o], R[:, o + 1])
    if ca.depends_on(expr, R[:, last]):
        raise ValueError(f"differentiating this law would need reference derivatives of order "
                         f"{last + 1}; references carry orders 0..{last}")
    return d


# =============================================================================
# numeric evaluation over samples
# =============================================================================
def _is_result(x) -> bool:
    return all(hasattr(x, a) for a in ("x", "t", "references", "params"))


def state_samples(x, nx):
    """States to evaluate a law at: a simulation result or an array.

    Parameters
    ----------
    x : SimulationResult or array_like
        A result (anything with attributes ``x``, ``t``, ``references`` and
        ``params``), or states of shape ``(n, nx)`` or ``(nx,)``.
    nx : int
        The design model's number of states.

    Returns
    -------
    X : numpy.ndarray
        Shape ``(n, nx)``.
    t : numpy.ndarray or None
        The result's times.
    result : object or None
        The result, if one was given.

    Examples
    --------
    >>> state_samples([0.0] * 12, 12)[0].shape
    (1, 12)
    """
    if _is_result(x):
        return x.x, x.t, x
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] not in (12, nx):
        raise ValueError(f"x must be a SimulationResult or an array of shape (n, {nx}), "
                         f"got shape {np.shape(x)}")
    if a.shape[1] == 12 and nx == 16:
        raise ValueError("this law needs the rotor speeds: x must have 16 columns")
    return a, None, None


def reference_samples(ref, n, t=None, result=None):
    """Reference values and derivatives at samples, shape ``(n, 6, 5)``.

    Parameters
    ----------
    ref : Scenario, dict or None
        A :class:`~quadctl.scenarios.Scenario` (exact derivatives at ``t``), a
        dict channel -> value / sequence of derivative orders / array over
        the samples, or ``None`` (the result's recorded references with
        derivatives by finite differences; zeros without a result).
    n : int
        Number of samples.
    t : numpy.ndarray, optional
        Sample times (needed by a Scenario).
    result : SimulationResult, optional
        Gives the recorded references.

    Returns
    -------
    numpy.ndarray

    Examples
    --------
    >>> reference_samples({"roll": (0.1, 0.2)}, 1)[0, 0].tolist()
    [0.1, 0.2, 0.0, 0.0, 0.0]
    """
    out = np.zeros((n, len(REF_CHANNELS), RefView.ORDERS))
    refs = getattr(ref, "references", None)
    if isinstance(refs, Mapping):  # a Scenario: references with exact derivatives
        if t is None:
            raise ValueError("a Scenario reference needs sample times: pass a SimulationResult")
        for i, c in enumerate(REF_CHANNELS):
            for o in range(RefView.ORDERS):
                out[:, i, o] = np.asarray(refs[c](t, o), dtype=float).reshape(-1)
        return out
    if ref is None:
        if result is not None:
            out[:, :, 0] = result.references
            for o in range(1, RefView.ORDERS):
                out[:, :, o] = (np.gradient(out[:, :, o - 1], result.t, axis=0)
                                if n > 2 else 0.0)
        return out
    if not isinstance(ref, dict):
        raise TypeError(f"ref must be a Scenario, a dict or None, got {type(ref).__name__}")
    if result is not None:
        out[:, :, 0] = result.references
    for ch, v in ref.items():
        i = reference_row(ch)
        a = np.asarray(v, dtype=float)
        out[:, i, :] = 0.0
        if a.ndim == 0:
            out[:, i, 0] = a
        elif a.ndim == 1 and a.size <= RefView.ORDERS and (n == 1 or a.size != n):
            out[:, i, :a.size] = a
        elif a.ndim == 1 and a.size == n:
            out[:, i, 0] = a
        elif a.ndim == 2 and a.shape[0] == n and a.shape[1] <= RefView.ORDERS:
            out[:, i, :a.shape[1]] = a
        else:
            raise ValueError(f"ref[{ch!r}] has shape {a.shape}; expected a scalar, up to "
                             f"{RefView.ORDERS} derivative orders, or an array over the "
                             f"{n} samples")
    return out


def evaluate_samples(fun, X, Rs, k, p, pc):
    """Map ``fun(x, vec(R), k, p, pc)`` over samples.

    Parameters
    ----------
    fun : casadi.Function
    X : numpy.ndarray
        States, shape ``(n, nx)``.
    Rs : numpy.ndarray
        References, shape ``(n, 6, 5)`` (:func:`reference_samples`).
    k, p, pc : array_like
        Gains, plant and controller parameters (the same for all samples).

    Returns
    -------
    list of numpy.ndarray
        One per output of ``fun``, shape ``(size, n)``.

    Examples
    --------
    >>> x, R = ca.SX.sym("x", 2), ca.SX.sym("R", 24)
    >>> k, p, pc = ca.SX.sym("k"), ca.SX.sym("p"), ca.SX.sym("pc")
    >>> f = ca.Function("f", [x, R, k, p, pc], [k * x[0] + R[0]])
    >>> evaluate_samples(f, np.ones((3, 2)), np.ones((3, 6, 4)), 2.0, 0.0, 0.0)[0].tolist()
    [[3.0, 3.0, 3.0]]
    """
    n = X.shape[0]
    Rf = Rs.transpose(0, 2, 1).reshape(n, -1)  # column-major flatten of each 6x4
    res = fun.map(n)(X.T, Rf.T, k, p, pc)
    if not isinstance(res, (list, tuple)):
        res = [res]
    return [np.asarray(r) for r in res]


def params_vector(params, default):
    """Parameter vector of a ``params`` argument.

    Parameters
    ----------
    params : QuadrotorParams or None
    default : QuadrotorParams
        Used for ``None``.

    Returns
    -------
    numpy.ndarray

    Examples
    --------
    >>> params_vector(None, QuadrotorParams()).shape
    (32,)
    """
    if params is None:
        return default.to_vector()
    if isinstance(params, QuadrotorParams):
        return params.to_vector()
    raise TypeError(f"params must be a QuadrotorParams or None, got {type(params).__name__}")


# =============================================================================
# results
# =============================================================================
@dataclass(frozen=True)
class LyapunovTrace:
    """A Lyapunov function and its time derivative along the closed loop.

    Attributes
    ----------
    t : numpy.ndarray or None
        Sample times [s] (``None`` when states were given without times).
    V : numpy.ndarray
        ``V`` at each sample, shape ``(n,)``.
    dV : numpy.ndarray
        ``dV/dt`` along the closed-loop vector field (computed symbolically,
        not by differencing), shape ``(n,)``.
    parts : dict
        Name -> ``(V_i, dV_i)`` arrays of the terms ``V`` is the sum of (per
        channel for sliding mode, per backstepping error for backstepping).

    Examples
    --------
    >>> tr = LyapunovTrace(None, np.ones(2), -np.ones(2), {})
    >>> bool(tr.decreasing)
    True
    """

    t: object
    V: np.ndarray
    dV: np.ndarray
    parts: dict = field(default_factory=dict)

    @property
    def decreasing(self) -> bool:
        """``True`` if ``dV/dt <= 0`` at every sample.

        Returns
        -------
        bool

        Examples
        --------
        >>> LyapunovTrace(None, np.ones(1), np.ones(1)).decreasing
        False
        """
        return bool(np.all(self.dV <= 0.0))


# =============================================================================
# the base class
# =============================================================================
def _check_model(model):
    from ..model import QuadrotorModel

    if model is not None and not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel or None, got {type(model).__name__}")
    return model


class DerivedLaw(Controller):
    """Base class of control laws derived from the model (see the module docstring).

    A subclass sets ``gains_type`` and implements :meth:`derive`; helpers
    for the common steps are :meth:`tracking_error` and
    :meth:`solve_wrench`.  Everything else (the symbolic :meth:`law`, the
    printed :meth:`expression` and ``latex``, :meth:`function`,
    :meth:`describe`, :meth:`evaluate`, :meth:`lyapunov`) comes from here.

    Parameters
    ----------
    model : QuadrotorModel, optional
        The design model (its structure: fidelity, actuation, actuator
        idealisation).  ``None``: design on the model the law is simulated
        with.  Its parameters only serve inspection (:meth:`expression`,
        :meth:`lyapunov`, ...); in a simulation the law uses the parameters
        the simulator says the controller believes.
    gains : Gains or dict, optional
        Default: ``gains_type()``.
    omega_r_iterations : int
        Fixed-point iterations closing the gyroscopic term at the wrench
        level (module docstring).  0 uses ``Omega_r = 0``.
    tilt_guard : float
        Lower bound on ``cos(phi) cos(theta)`` in the altitude input gain,
        in ``(0, 1]``.
    saturation : {None, "priority"}
        ``None``: the law as derived.  ``"priority"``: the law's wrench is
        made feasible for the rotor-speed limits of the parameters it
        believes, with attitude priority (:func:`feasible_wrench`; module
        docstring, step 5); unchanged wherever nothing saturates.  The
        parameters it believes are the design parameters of the run: the
        simulated model's ``params`` (``QuadrotorParams()`` limits the
        rotors to a thrust-to-weight ratio of 2), or ``simulate(...,
        design=...)``; the law's own ``model=`` only gives the structure
        it is derived on.  With ``omega_max = inf`` the option does
        nothing, and :func:`~quadctl.simulate` and the campaigns warn.

    Attributes
    ----------
    law_channels : tuple of Channel
        Class attribute: the controlled channels (:data:`LAW_CHANNELS`).
    model, omega_r_iterations, tilt_guard, saturation
        The constructor options.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> import quadctl as qc
    >>> @dataclass(frozen=True)
    ... class PDGains(qc.Gains):
    ...     kp: float = 4.0
    ...     kd: float = 4.0
    >>> class PD(DerivedLaw):                  # y'' = yd'' + kd e' + kp e on every channel
    ...     gains_type = PDGains
    ...     def derive(self, model, x, R, k, p, omega_r=None):
    ...         K = PDGains.symbols(k)
    ...         v = []
    ...         for c in self.law_channels:
    ...             e, de, ydd = self.tracking_error(x, R, c)
    ...             v.append(ydd + K["kd"] * de + K["kp"] * e)
    ...         return self.solve_wrench(model, x, p, ca.vertcat(*v), omega_r)
    >>> U = PD().expression("roll")
    >>> sorted(str(s) for s in ca.symvar(U))[:4]      # the exact model: the full inertia tensor
    ['Ixx', 'Ixy', 'Ixz', 'Iyy']
    """

    law_channels: ClassVar[tuple[Channel, ...]] = LAW_CHANNELS
    function_name: ClassVar[str] = "law_wrench"
    output = "wrench"
    state_names = ()

    def __init__(self, model=None, gains=None, *, omega_r_iterations: int = 2,
                 tilt_guard: float = 0.2, saturation=None):
        super().__init__(gains)
        if saturation not in SATURATIONS:
            raise ValueError(f"saturation must be one of {SATURATIONS}, got {saturation!r}")
        self.saturation = saturation
        self.model = _check_model(model)
        if not is_int(omega_r_iterations) or omega_r_iterations < 0:
            raise ValueError(f"omega_r_iterations must be a non-negative int, got "
                             f"{omega_r_iterations!r}")
        self.omega_r_iterations = int(omega_r_iterations)
        if not is_real(tilt_guard) or not (
                0 < tilt_guard <= 1 and math.isfinite(tilt_guard)):
            raise ValueError(f"tilt_guard must be in (0, 1], got {tilt_guard!r}")
        self.tilt_guard = float(tilt_guard)

    # -- what a subclass provides ----------------------------------------------
    @abc.abstractmethod
    def derive(self, model, x, R, k, p, omega_r=None):
        """The law in symbols: the command and its named parts.

        Parameters
        ----------
        model : QuadrotorModel
            The design model.
        x : casadi.SX
            Plant state.
        R : casadi.SX
            Reference matrix symbol, rows
            :data:`~quadctl.controllers.base.REF_CHANNELS`, columns the
            derivative orders (a plain symbol, so derivatives along the flow
            can be taken).
        k, p : casadi.SX
            Gains and the parameters the law believes.
        omega_r : casadi.SX, optional
            ``Omega_r`` to use (the printed, "measured" form); ``None``: closed
            by the fixed point (or measured at the voltage level).

        Returns
        -------
        cmd : casadi.SX
            The command, shape (4,), at level :attr:`output`.
        parts : dict
            Named intermediate expressions (e.g. ``"e"``, ``"f"``, ``"g"``).
        """

    def law_signals(self, parts) -> dict:
        """Signals :meth:`law` reports: name -> expression of ``parts``.

        Default: the per-channel tracking errors ``e_<channel>`` if ``parts``
        has ``"e"``.

        Parameters
        ----------
        parts : dict
            As returned by :meth:`derive`.

        Returns
        -------
        dict
        """
        if "e" not in parts:
            return {}
        return {f"e_{c.name}": parts["e"][i] for i, c in enumerate(self.law_channels)}

    def lyapunov_terms(self, parts) -> dict:
        """The terms of the law's Lyapunov function, name -> expression.

        Laws with a Lyapunov design (sliding mode, backstepping) override
        it; the default raises ``TypeError``.

        Parameters
        ----------
        parts : dict
            As returned by :meth:`derive`.

        Returns
        -------
        dict
        """
        raise TypeError(f"{type(self).__name__} defines no Lyapunov function "
                        f"(override lyapunov_terms)")

    # -- helpers for derive ------------------------------------------------------
    @staticmethod
    def tracking_error(x, R, channel):
        """Error, its rate and the reference acceleration of one channel.

        Parameters
        ----------
        x : casadi.SX
            Plant state.
        R : casadi.SX
            Reference matrix.
        channel : str or Channel

        Returns
        -------
        e, de, ydd : casadi.SX
            ``y_d - y``, ``y_d' - y'`` and ``y_d''``.
        """
        c = _channel(channel)
        r = reference_row(c)
        return R[r, 0] - x[c.index], R[r, 1] - x[c.rate_index], R[r, 2]

    def affine_split(self, model, x, p):
        """``y'' = F + G w`` of :attr:`law_channels`, ``G`` with the tilt guard.

        Parameters
        ----------
        model : QuadrotorModel
        x, p : casadi.SX

        Returns
        -------
        dict
            ``"f"`` (``F``), ``"g"`` (``G`` unguarded), ``"g_guarded"`` and
            ``"Omega_r"`` (the free symbol).
        """
        F, G, Or = channel_dynamics(model, x, p, channels=self.law_channels)
        Gs = guard_altitude(G, x, self.tilt_guard, self.law_channels)
        return {"f": F, "g": G, "g_guarded": Gs, "Omega_r": Or}

    def solve_wrench(self, model, x, p, v, omega_r=None, split=None):
        """The wrench that gives the channel accelerations ``v``: ``G^-1 (v - F)``.

        With the rotor-speed fixed point (or the given ``Omega_r``), the
        tilt guard and, with ``saturation="priority"``, made feasible for the
        rotors (:func:`feasible_wrench`, inside the fixed point).

        Parameters
        ----------
        model : QuadrotorModel
        x, p : casadi.SX
        v : casadi.SX
            Desired ``y''`` per channel of :attr:`law_channels`.
        omega_r : casadi.SX, optional
            ``Omega_r`` to use; ``None``: :func:`close_omega_r`.
        split : dict, optional
            A precomputed :meth:`affine_split`.

        Returns
        -------
        U : casadi.SX
            ``(U1, U2, U3, U4)``.
        parts : dict
            The :meth:`affine_split` and ``"v"``.
        """
        split = self.affine_split(model, x, p) if split is None else split
        F, Gs, Or = split["f"], split["g_guarded"], split["Omega_r"]
        chans = self.law_channels

        def wrench_of(or_value):
            Fi, Gi = ca.substitute([F, Gs], [Or], [or_value])
            U = to_wrench(solve_channels(Gi, v - Fi), chans)
            return U if self.saturation is None else feasible_wrench(model, U, p)

        if omega_r is not None:
            U = wrench_of(omega_r)
        else:
            U = close_omega_r(model, x, p, wrench_of, self.omega_r_iterations)
        return U, dict(split, v=v)

    # -- the design model ----------------------------------------------------------
    def default_design_model(self):
        """The design model used when neither the law nor the call gives one.

        Returns
        -------
        QuadrotorModel
            Table 3.1 at the wrench level.
        """
        from ..model import QuadrotorModel

        return QuadrotorModel()

    def design_model(self, model=None):
        """The model the law is derived on.

        Parameters
        ----------
        model : QuadrotorModel, optional
            The plant (used when the law has no design model of its own).

        Returns
        -------
        QuadrotorModel

        Raises
        ------
        ValueError
            If the law's design model and ``model`` have different states.
        """
        if self.model is not None:
            if model is not None and model.nx != self.model.nx:
                raise ValueError(f"the design model has {self.model.nx} states but the plant has "
                                 f"{model.nx}; use design and plant models of the same actuation")
            return self.model
        return model if model is not None else self.default_design_model()

    def idle_options(self, params) -> tuple:
        """``saturation="priority"`` changes nothing for rotors the law believes
        unlimited (``omega_max = inf``, ``omega_min = 0``): say so.

        Parameters
        ----------
        params : QuadrotorParams
            The parameters the law believes.

        Returns
        -------
        tuple of str
        """
        if self.saturation == "priority" and not math.isfinite(params.omega_max) \
                and params.omega_min == 0:
            return (f"{type(self).__name__}(saturation='priority') changes nothing here: the "
                    f"parameters the law believes have omega_max = inf (no rotor limit to "
                    f"respect); give it limited rotors (simulate(..., design=...) or the "
                    f"model's params) or drop the option",)
        return ()

    def structure_key(self):
        """Everything that changes the law's structure (options, design model).

        Returns
        -------
        tuple
        """
        m = self.model
        design = None if m is None else m.structure_key()
        return super().structure_key() + (self.omega_r_iterations, self.tilt_guard, design,
                                          self.saturation)

    # -- the Controller contract -----------------------------------------------------
    def law(self, model, x, xc, ref, k, pc) -> ControlLaw:
        """The symbolic law (see :meth:`Controller.law`): :meth:`derive` on the
        design model, with the reference substituted.

        Parameters
        ----------
        model : QuadrotorModel
        x, xc : casadi.SX
        ref : RefView
        k, pc : casadi.SX

        Returns
        -------
        ControlLaw
            Signals from :meth:`law_signals`.
        """
        dm = self.design_model(model)
        R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        cmd, parts = self.derive(dm, x, R, k, pc)
        sig = self.law_signals(parts)
        out = ca.substitute([cmd] + list(sig.values()), [R], [reference_matrix(ref)])
        return ControlLaw(out[0], ca.SX(0, 1), dict(zip(sig, out[1:])))

    # -- inspection ------------------------------------------------------------------
    def channel_position(self, channel) -> int:
        """Position of a channel in :attr:`law_channels`.

        Parameters
        ----------
        channel : str
            A channel name or alias (``"roll"``, ``"phi"``, ...).

        Returns
        -------
        int

        Raises
        ------
        ValueError
            For an unknown channel or one the law does not control.
        """
        try:
            c = _channel(channel)
        except (TypeError, ValueError):
            c = None
        if c is None or c not in self.law_channels:
            raise ValueError(f"unknown channel {channel!r}; expected one of "
                             f"{tuple(c.name for c in self.law_channels)} or "
                             f"{tuple(c.state for c in self.law_channels)}")
        return self.law_channels.index(c)

    def symbols(self, model=None) -> dict:
        """The named symbols :meth:`expression` is written in.

        Parameters
        ----------
        model : QuadrotorModel, optional
            Design model (default: the law's, else :meth:`default_design_model`).

        Returns
        -------
        dict
            See :func:`named_symbols`.
        """
        dm = self.design_model(model)
        key = (dm.state_names, dm.input_names)
        cache = self.__dict__.setdefault("_sym_cache", {})
        if key not in cache:
            cache[key] = named_symbols(dm, self.gains_type)
        return cache[key]

    def named(self, model=None, omega_r: str = "measured"):
        """:meth:`derive` in the named symbols of :meth:`symbols`.

        Parameters
        ----------
        model : QuadrotorModel, optional
        omega_r : {"measured", "closed"}
            ``"measured"``: ``Omega_r`` is the free symbol ``Omega_r`` (the
            thesis's view); ``"closed"``: the fixed point used in simulation.

        Returns
        -------
        dm : QuadrotorModel
        S : dict
            The symbols.
        cmd : casadi.SX
        parts : dict
        """
        if omega_r not in ("measured", "closed"):
            raise ValueError(f"omega_r must be 'measured' or 'closed', got {omega_r!r}")
        dm = self.design_model(model)
        S = self.symbols(dm)
        cmd, parts = self.derive(dm, S["x"], S["R"], S["k"], S["p"],
                                 S["Omega_r"] if omega_r == "measured" else None)
        return dm, S, cmd, parts

    def expression(self, channel: str, *, omega_r: str = "measured", model=None):
        """The derived command of one channel as a CasADi expression.

        Parameters
        ----------
        channel : str
            ``"roll"``, ``"pitch"``, ``"yaw"``, ``"altitude"`` (or the state
            names); gives that channel's input (``U2, U3, U4, U1``).
        omega_r : {"measured", "closed"}
            As :meth:`named`.
        model : QuadrotorModel, optional

        Returns
        -------
        casadi.SX
            In the named symbols of :meth:`symbols`.
        """
        i = self.channel_position(channel)
        _, _, cmd, _ = self.named(model, omega_r)
        return cmd[self.law_channels[i].input_index]

    def function(self, *, omega_r: str = "measured", model=None) -> ca.Function:
        """The derived command as a named CasADi Function.

        Parameters
        ----------
        omega_r : {"measured", "closed"}
            As :meth:`named`.
        model : QuadrotorModel, optional

        Returns
        -------
        casadi.Function
            ``f(x, R, k, p, Omega_r) -> U`` (``R`` the 6 x 5 reference matrix,
            ``U = (U1..U4)``).  With ``omega_r="closed"`` the ``Omega_r``
            input is ignored.
        """
        dm, S, cmd, _ = self.named(model, omega_r)
        return ca.Function(self.function_name, [S["x"], S["R"], S["k"], S["p"], S["Omega_r"]],
                           [cmd], ["x", "R", "k", "p", "Omega_r"], ["U"])

    def describe(self, model=None) -> str:
        """Readable text of each derived channel law (``Omega_r`` measured).

        Parameters
        ----------
        model : QuadrotorModel, optional

        Returns
        -------
        str
        """
        dm, S, cmd, parts = self.named(model)
        lines = [f"{self._describe_title()}, derived from {dm!r}"]
        for i, c in enumerate(self.law_channels):
            lines.append("")
            lines.append(f"{c.name}: {c.state}'' = f + g {c.input}")
            if "f" in parts:
                lines.append(f"  f = {ca.simplify(parts['f'][i])}")
                lines.append(f"  g = {ca.simplify(parts['g'][i, i])}")
            lines.extend(self._describe_channel(c))
            lines.append(f"  {c.input} = {ca.simplify(cmd[c.input_index])}")
        how = ("measured" if dm.actuation == "voltage"
               else f"{self.omega_r_iterations} fixed-point iterations")
        lines.append("")
        lines.append("; ".join(self._describe_notes() + [
            f"Omega_r = -Omega1 + Omega2 - Omega3 + Omega4 ({how} in simulation)"]))
        return "\n".join(lines)

    def _describe_title(self) -> str:
        return type(self).__name__

    def _describe_channel(self, channel) -> list:
        """Extra lines of :meth:`describe` for one channel (before its command)."""
        return []

    def _describe_notes(self) -> list:
        """Notes of the last line of :meth:`describe`."""
        return []

    # -- numeric evaluation -----------------------------------------------------------
    def _sampling(self, x, ref, params, controller_params, model):
        dm = self.design_model(model)
        X, t, result = state_samples(x, dm.nx)
        Rn = reference_samples(ref, X.shape[0], t, result)
        default = result.params if result is not None else dm.params
        p = params_vector(params, default)
        pc = params_vector(controller_params, default) if controller_params is not None else p
        xs = ca.SX.sym("x", dm.nx)
        R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        k = ca.SX.sym("k", len(self.gains_type.names()))
        ps, pcs = ca.SX.sym("p", dm.np), ca.SX.sym("pc", dm.np)
        return dm, X, t, Rn, p, pc, (xs, R, k, ps, pcs)

    def evaluate(self, names, x, ref=None, *, params=None, controller_params=None,
                 model=None) -> dict:
        """Parts of the law (or the command) at samples.

        Parameters
        ----------
        names : str or sequence of str
            Keys of :meth:`derive`'s ``parts`` (``"e"``, ``"v"``, ...) or
            ``"cmd"``.
        x : SimulationResult or array_like, shape (n, nx) or (nx,)
        ref : Scenario or dict, optional
            See :func:`reference_samples`.
        params : QuadrotorParams, optional
            Plant parameters (default: the result's, else the design model's).
        controller_params : QuadrotorParams, optional
            Parameters the law believes (default: ``params``).
        model : QuadrotorModel, optional

        Returns
        -------
        dict
            Name -> array of shape ``(n, size)``.
        """
        names = [names] if isinstance(names, str) else list(names)
        dm, X, t, Rn, p, pc, (xs, R, k, ps, pcs) = self._sampling(
            x, ref, params, controller_params, model)
        cmd, parts = self.derive(dm, xs, R, k, pcs)
        parts = dict(parts, cmd=cmd)
        unknown = [n for n in names if n not in parts]
        if unknown:
            raise ValueError(f"unknown part(s) {unknown}; {type(self).__name__} has "
                             f"{sorted(parts)}")
        f = ca.Function("law_eval", [xs, ca.vec(R), k, ps, pcs],
                        [ca.densify(ca.vec(parts[n])) for n in names])
        res = evaluate_samples(f, X, Rn, self.gains.to_vector(), p, pc)
        return {n: r.T for n, r in zip(names, res)}

    def lyapunov(self, x, ref=None, *, params=None, controller_params=None,
                 model=None) -> LyapunovTrace:
        """The terms of :meth:`lyapunov_terms` and ``dV/dt`` along the closed loop.

        ``dV/dt`` is computed symbolically along the closed-loop vector field
        (the plant driven by this law, :func:`plant_flow`), not by
        differencing samples.

        Parameters
        ----------
        x : SimulationResult or array_like, shape (n, nx) or (nx,)
        ref : Scenario or dict, optional
            References: a Scenario (exact derivatives at the result's times),
            a dict channel -> value, sequence of derivative orders ``(r, r',
            r'', r''')`` or array over the samples; ``None``: the result's
            recorded references (derivatives by finite differences; exact for
            constant references), or zeros for a bare state array.
        params : QuadrotorParams, optional
            Plant parameters (default: the result's, else the design model's).
        controller_params : QuadrotorParams, optional
            Parameters the law believes (default: ``params``).
        model : QuadrotorModel, optional

        Returns
        -------
        LyapunovTrace
            ``parts`` holds ``(V_i, dV_i)`` per term.
        """
        dm, X, t, Rn, p, pc, (xs, R, k, ps, pcs) = self._sampling(
            x, ref, params, controller_params, model)
        cmd, parts = self.derive(dm, xs, R, k, pcs)
        xdot = plant_flow(dm, xs, cmd, ps, self.output)
        terms = self.lyapunov_terms(parts)
        names = list(terms)
        Vs = ca.vertcat(*[terms[n] for n in names])
        dVs = ca.vertcat(*[time_derivative(terms[n], xs, xdot, R) for n in names])
        f = ca.Function("law_lyap", [xs, ca.vec(R), k, ps, pcs], [Vs, dVs])
        V, dV = evaluate_samples(f, X, Rn, self.gains.to_vector(), p, pc)
        out = {n: (V[i].ravel(), dV[i].ravel()) for i, n in enumerate(names)}
        return LyapunovTrace(t, V.sum(axis=0).ravel(), dV.sum(axis=0).ravel(), out)
