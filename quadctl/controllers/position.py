"""An outer position loop around any attitude law: fly to a point, follow a trajectory.

The thesis controls roll, pitch, yaw and altitude only, so the horizontal
position drifts.  :class:`PositionController` closes the position loop
around an *inner* law (:class:`~quadctl.PID`, :class:`~quadctl.SlidingMode`,
:class:`~quadctl.Backstepping` at the wrench level, or a user's law with a
wrench output):

1. **The acceleration asked for.**  With the position ``p = (x, y, z)``, the
   references ``p_r`` and their derivatives (the rows ``x, y, z`` of the
   reference matrix) and an integrator ``xi' = p_r - p`` per axis,
   ``a_d = p_r'' + Kd (p_r' - p') + Kp (p_r - p) + Ki xi``.
2. **The force the rotors must give.**  ``F = m (a_d + g e3) + Kt p'``
   (the model's drag, with the parameters the controller believes).  Its
   vertical part is kept at least ``min_thrust m g``; its horizontal part
   is scaled down so that the tilt ``atan(|F_h| / F_z)`` stays within
   ``tilt_max`` (the *tilt limit*).
3. **The attitude and thrust that give it.**  In the frame turned by the
   yaw reference ``psi_r`` (free: any yaw reference is followed),
   ``a1 = F_x cos psi_r + F_y sin psi_r`` and ``a2 = F_x sin psi_r - F_y
   cos psi_r``; the model's ``R e3`` (eq 3.1) equals ``F / |F|`` for
   ``theta_d = atan2(a1, F_z)`` and ``phi_d = atan2(a2, sqrt(a1^2 + F_z^2))``.
   The thrust keeps the vertical force exact for the attitude the vehicle
   actually has, ``U1 = F_z / max(cos phi cos theta, thrust_guard)``
   (vertical priority; the guard keeps ``U1`` finite near 90 degrees).
4. **The derivatives the inner law needs.**  Sliding mode and backstepping
   track ``phi_d, theta_d`` with their first and second time derivatives.
   They are computed *symbolically from the outer law*, by differentiating
   ``phi_d(x, xi, R)`` along the closed-loop flow (the derivative of
   :func:`~quadctl.controllers.derived.time_derivative`, with the state and
   all reference columns seeded in one forward-mode sweep): ``p''`` is the
   model's translational acceleration under the thrust ``U1`` (eq 4.11
   form, drag included), ``xi' = p_r - p`` and the reference columns are
   functions of time whose derivative is the next column.  ``phi_d`` depends
   on the angles but not on the body rates, so ``phi_d'`` needs no angular
   acceleration, and ``phi_d''`` (which needs the position reference's
   fourth derivative, the *snap*) needs none either: nothing is dropped and
   nothing is finite-differenced.  The third derivative would need the
   angular acceleration, i.e. the inner law's own output; the inner law
   gets zero there, and building the law checks that its command does not
   use it (a ``ValueError`` names the law otherwise).
5. **The inner law** gets a reference matrix whose roll and pitch rows are
   ``(phi_d, phi_d', phi_d'')``, whose yaw row is the yaw reference, and
   whose altitude row is ``(z, z', z''(U1))``, so that a derived law's
   altitude channel asks for the same thrust (its rotor-speed estimate of
   the gyroscopic term is then consistent).  Its ``U2, U3, U4`` are applied;
   ``U1`` is the outer loop's.

Who flies the altitude (``altitude=``).  The steps above are the default,
``altitude="outer"``: the outer loop computes ``U1`` for every inner law, so
all laws fly z alike (the ``z_*`` gains).  With ``altitude="inner"`` the inner
law's own altitude channel flies it:

* **Its thrust first.**  The inner law is built on its own reference
  symbols, and its ``U1`` must not depend on the roll and pitch rows it is
  about to receive, which are computed from that thrust; building the loop
  checks this structurally (``ca.depends_on``) and raises a ``ValueError``
  naming the law otherwise (a law that saturates its wrench jointly,
  ``saturation="priority"``, is such a law).  Its altitude row is the
  trajectory's own, ``z_r`` and its four derivatives; ``U1`` is applied as
  the law computes it.
* **The vertical force** of step 2 is then the one that thrust gives:
  ``F_z = max(U1|_{phi = theta = 0}, min_thrust m g)``, the inner law's
  thrust evaluated at level attitude (the rest of the state as it is).  For
  an altitude channel that compensates the tilt (``SlidingMode``,
  ``Backstepping``, ``PID(gravity="tilt")``, the defaults) that is exactly
  ``U1 cos phi cos theta``, the vertical force the applied thrust gives
  (inside their tilt guards), and in the outer mode ``U1 cos phi cos theta =
  F_z`` too.  With the actual angles instead, ``phi_d`` would depend on the
  angles, ``phi_d'`` on the body rates and ``phi_d''`` on the angular
  acceleration, the inner law's own output.  The horizontal force, the tilt
  limit and steps 3-4 are unchanged; ``thrust_guard`` is unused.
* **The derivatives** ``phi_d', phi_d''`` are taken along the flow with the
  thrust applied, the inner law's: ``p''`` under its ``U1``, and, since
  ``F_z`` reads the inner law's states (a PID's altitude integrator), those
  states flow with the inner law's own ``xc'``.  Building the loop checks
  that this needs neither the angular acceleration (an altitude channel
  reading the body rates) nor the attitude rows (inner states driven by
  them); a ``ValueError`` names the law otherwise.
* **The outer z axis is idle.**  ``z_kp, z_ki, z_kd`` change nothing (the
  simulator warns, through :meth:`PositionController.idle_options`, when
  they differ from their defaults).  The states keep their names: ``int_z``
  still integrates ``z_r - z`` (a record of the integrated altitude error,
  not fed back), so results of both options have the same columns.
* **Caveats.**  ``phi_d`` now moves with the inner law's thrust, so the
  attitude asked for inherits the altitude channel's bandwidth: a
  discontinuous altitude channel (``SlidingMode(switching="sign")``) makes
  ``phi_d`` jump (use ``"tanh"`` or ``"saturation"``), and an error in the
  believed vertical acceleration (a mass the law does not know) enters
  ``phi_d'`` multiplied by the channel's gains (the Table 5.15 sliding mode
  has ``c = 600`` 1/s).  With exact knowledge the loop is exact either way.

:attr:`PositionController.altitude_source` (``"outer loop"``, ``"inner law
(SlidingMode)"``) is recorded in each result, and
:func:`~quadctl.tracking.tracking_table` states it in its notes.

With exact inner tracking (sliding mode and backstepping reach ``phi =
phi_d`` with the feedforward above), ``p'' = a_d`` and the position error
obeys ``e''' + Kd e'' + Kp e' + Ki e = 0``: the default gains put its three
poles at -2 rad/s.

The controller states are the three position integrators ``int_x, int_y,
int_z`` followed by the inner law's states; the gains are the outer gains
(:class:`PositionGains`) followed by the inner law's, in one gains class
per inner gains class (``PositionGains_PIDGains``, ...), so tuners and the
compiled closed loop treat them like any other law's.

Examples
--------
>>> import quadctl as qc
>>> from quadctl.controllers.position import PositionController
>>> ctrl = PositionController(qc.SlidingMode())
>>> ctrl.state_names
('int_x', 'int_y', 'int_z')
>>> ctrl.gains.x_kp, ctrl.gains.altitude_c
(12.0, 600.0)
>>> sc = qc.Scenario(x0={"z": 1.0}, references={"x": 0.5, "z": 1.0}, t_final=6.0)
>>> r = qc.simulate(qc.QuadrotorModel(), ctrl, sc)        # a 0.5 m step in x
>>> abs(float(r["x"][-1]) - 0.5) < 0.01, abs(float(r["z"][-1]) - 1.0) < 1e-6
(True, True)

The inner law's altitude channel instead (here the sliding surface ``s = c e +
e'`` of the z error):

>>> inner = PositionController(qc.SlidingMode(switching="tanh"), altitude="inner")
>>> up = qc.Scenario(x0={"z": 1.0}, references={"z": 1.2}, t_final=2.0)
>>> r = qc.simulate(qc.QuadrotorModel(ideal_actuators=True), inner, up)
>>> r.altitude_source, bool(abs(float(r["z"][-1]) - 1.2) < 0.12)
('inner law (SlidingMode)', True)
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._validate import is_real
from ..channels import ANGLE_CHANNELS
from ..channels import channel as _channel
from .base import REF_CHANNELS, Controller, ControlLaw, Gains, RefView, gain
from .derived import reference_matrix, reference_row

__all__ = ["PositionController", "PositionGains", "position_gains_type", "AXES",
           "ALTITUDE_SOURCES"]

AXES = tuple(_channel(n) for n in "xy") + (_channel("altitude"),)
"""The position channels in the order of the outer loop's vectors: x, y, z."""

_ROLL, _PITCH, _YAW = (_channel(n) for n in ANGLE_CHANNELS)
_ALT = _channel("altitude")

ALTITUDE_SOURCES = ("outer", "inner")
"""Who flies z in a :class:`PositionController` (its ``altitude`` option): the outer
loop (``U1`` from the ``z_*`` gains) or the inner law's own altitude channel."""


@dataclass(frozen=True)
class PositionGains(Gains):
    """Gains of the outer position loop (per axis ``x, y, z``).

    ``a_d = p_r'' + Kd (p_r' - p') + Kp (p_r - p) + Ki xi`` per axis (see
    :mod:`quadctl.controllers.position`).  The defaults put the three
    poles of each axis at -2 rad/s, ``(s + 2)^3 = s^3 + 6 s^2 + 12 s + 8``:
    slower than the inner attitude loops of the thesis's laws, fast enough
    for a 2 m figure-eight of 8 s.

    Attributes
    ----------
    x_kp, y_kp, z_kp : float
        Position error gains [1/s^2].  Default 12.
    x_ki, y_ki, z_ki : float
        Integrated position error gains [1/s^3].  Default 8.
    x_kd, y_kd, z_kd : float
        Velocity error gains [1/s].  Default 6.

    Examples
    --------
    >>> PositionGains().z_kd
    6.0
    >>> PositionGains.names()[:3]
    ('x_kp', 'x_ki', 'x_kd')
    """

    x_kp: float = gain(12.0, "x position error gain [1/s^2]")
    x_ki: float = gain(8.0, "x integrated position error gain [1/s^3]")
    x_kd: float = gain(6.0, "x velocity error gain [1/s]")
    y_kp: float = gain(12.0, "y position error gain [1/s^2]")
    y_ki: float = gain(8.0, "y integrated position error gain [1/s^3]")
    y_kd: float = gain(6.0, "y velocity error gain [1/s]")
    z_kp: float = gain(12.0, "z position error gain [1/s^2]")
    z_ki: float = gain(8.0, "z integrated position error gain [1/s^3]")
    z_kd: float = gain(6.0, "z velocity error gain [1/s]")


_Z_GAINS = tuple(f"{_ALT.state}_{t}" for t in ("kp", "ki", "kd"))
"""The outer gains of the z axis (unused with ``altitude="inner"``)."""


def _flow_derivative(expr, z, zdot, R):
    """Total time derivative of ``expr(z, R)`` along ``z' = zdot``, in one sweep.

    The same quantity as :func:`~quadctl.controllers.derived.time_derivative`
    (reference column ``o`` has derivative column ``o + 1``), but the state
    and the reference columns are one seed of a single forward-mode sweep
    instead of one sweep each: differentiating twice along the flow then
    costs a few times the expression, not ``(1 + orders)^2`` times.

    Raises
    ------
    ValueError
        If ``expr`` depends on the last reference column.
    """
    last = R.shape[1] - 1
    if ca.depends_on(expr, R[:, last]):
        raise ValueError(f"differentiating this law would need reference derivatives of order "
                         f"{last + 1}; references carry orders 0..{last}")
    return ca.jtimes(expr, ca.vertcat(z, ca.vec(R[:, :last])),
                     ca.vertcat(zdot, ca.vec(R[:, 1:])))


_COMBINED: dict = {}


def position_gains_type(inner_type: type) -> type:
    """The gains class of a position loop around a law with gains ``inner_type``.

    Its fields are those of :class:`PositionGains` followed by those of
    ``inner_type``; its ``PRESETS`` are the inner class's presets with the
    outer defaults.  One class per inner class (cached, and importable
    from this module under its name, so instances pickle).

    Parameters
    ----------
    inner_type : type
        A :class:`~quadctl.controllers.base.Gains` subclass.

    Returns
    -------
    type

    Raises
    ------
    TypeError
        If ``inner_type`` is not a Gains subclass.
    ValueError
        If a field name of ``inner_type`` is also an outer gain.

    Examples
    --------
    >>> from quadctl import PIDGains
    >>> G = position_gains_type(PIDGains)
    >>> G.__name__, G.names()[9]
    ('PositionGains_PIDGains', 'roll_kp')
    >>> G.preset("pso").roll_kp == PIDGains.preset("pso").roll_kp
    True
    """
    if not (isinstance(inner_type, type) and issubclass(inner_type, Gains)):
        raise TypeError(f"inner_type must be a Gains subclass, got {inner_type!r}")
    cls = _COMBINED.get(inner_type)
    if cls is not None:
        return cls
    outer = dataclasses.fields(PositionGains)
    inner = dataclasses.fields(inner_type)
    clash = {f.name for f in outer} & {f.name for f in inner}
    if clash:
        raise ValueError(f"{inner_type.__name__} has gains named like the position loop's: "
                         f"{sorted(clash)}")
    spec = [(f.name, float, dataclasses.field(default=f.default, metadata=f.metadata))
            for f in outer + inner]
    name = f"PositionGains_{inner_type.__name__}"
    cls = dataclasses.make_dataclass(name, spec, bases=(Gains,), frozen=True,
                                     namespace={"__module__": __name__})
    defaults = PositionGains().to_dict()
    cls.PRESETS = {k: {**defaults, **v} for k, v in inner_type.PRESETS.items()}
    cls.__doc__ = (f"Gains of a position loop around a law with {inner_type.__name__}: "
                   f"the outer gains of PositionGains, then {inner_type.__name__}'s.")
    _COMBINED[inner_type] = cls
    setattr(sys.modules[__name__], name, cls)
    return cls


def _positive(name, v, hi=math.inf):
    if not is_real(v) or not (0 < v < hi):
        raise ValueError(f"{name} must be a number in (0, {hi:g}), got {v!r}")
    return float(v)


class PositionController(Controller):
    """The outer position loop around an inner attitude law (module docstring).

    Parameters
    ----------
    inner : Controller
        The attitude law; its output must be the wrench (``output ==
        "wrench"``: :class:`~quadctl.PID`, :class:`~quadctl.SlidingMode`,
        ``Backstepping(level="wrench")``, a user's wrench law).
    gains : Gains or dict, optional
        :class:`PositionGains` (the inner law keeps its gains), an instance
        of the combined class (:func:`position_gains_type`), or a dict of
        any of the combined fields.  Default: :class:`PositionGains` and the
        inner law's current gains.
    tilt_max : float
        Tilt limit [rad] of the thrust direction asked for, in ``(0, pi/2)``.
        Default 35 degrees.
    min_thrust : float
        Lower bound of the vertical force asked for, as a fraction of the
        weight ``m g`` (the loop never asks to fall faster than
        ``(1 - min_thrust) g``).  Default 0.2.
    thrust_guard : float
        Lower bound of ``cos phi cos theta`` in ``U1 = F_z / (cos phi cos
        theta)``.  Default 0.2 (inactive below 78.5 degrees of tilt).
        Unused with ``altitude="inner"``.
    altitude : {"outer", "inner"}
        Who flies z.  ``"outer"`` (default): the outer loop's ``U1`` from
        the ``z_*`` gains (the inner law's altitude channel is handed the
        flown altitude, so it asks for the same thrust).  ``"inner"``: the
        inner law's own altitude channel, given the trajectory's z reference
        row; its ``U1`` is applied, and the outer ``z_*`` gains do nothing
        (a warning says so when they were changed; module docstring,
        *Who flies the altitude*).  A structural option: the two compile
        different loops.

    Attributes
    ----------
    inner : Controller
        The inner (attitude and thrust) law; the controller's gains class is
        ``position_gains_type(type(inner.gains))``.
    state_names : tuple of str
        ``int_x, int_y, int_z`` then the inner law's states (the same names
        for both ``altitude`` options).
    altitude : str
        ``"outer"`` or ``"inner"``, as given.

    Raises
    ------
    TypeError
        If ``inner`` is not a Controller.
    ValueError
        If the inner law does not output the wrench, or an option is out of
        range.  With ``altitude="inner"``, when the loop is built: if the
        inner law's ``U1`` reads the roll or pitch reference rows (the
        message names the law).

    Examples
    --------
    >>> import quadctl as qc
    >>> pc = PositionController(qc.PID.preset("pso"), {"x_kp": 9.0})
    >>> pc.gains.x_kp, pc.gains.roll_kp, pc.n_states
    (9.0, 25.75, 7)
    >>> PositionController(qc.SlidingMode(switching="tanh"), altitude="inner")
    ...                                                    # doctest: +ELLIPSIS
    PositionController(SlidingMode(switching='tanh', ...), tilt_max=35 deg, altitude='inner')
    >>> PositionController(qc.Backstepping())
    Traceback (most recent call last):
    ...
    ValueError: the inner law Backstepping outputs 'voltage'; the position loop needs a law whose output is the wrench (PID, SlidingMode, Backstepping(level='wrench'))
    """

    output = "wrench"

    def __init__(self, inner, gains=None, *, tilt_max: float = math.radians(35.0),
                 min_thrust: float = 0.2, thrust_guard: float = 0.2, altitude: str = "outer"):
        if not isinstance(inner, Controller):
            raise TypeError(f"inner must be a quadctl Controller, got {type(inner).__name__}")
        if inner.output != "wrench":
            raise ValueError(f"the inner law {type(inner).__name__} outputs {inner.output!r}; "
                             f"the position loop needs a law whose output is the wrench "
                             f"(PID, SlidingMode, Backstepping(level='wrench'))")
        self.inner = inner
        self.gains_type = position_gains_type(inner.gains_type)
        self.tilt_max = _positive("tilt_max", tilt_max, math.pi / 2)
        self.min_thrust = _positive("min_thrust", min_thrust, 1.0)
        self.thrust_guard = _positive("thrust_guard", thrust_guard, 1.0)
        if not isinstance(altitude, str) or altitude not in ALTITUDE_SOURCES:
            raise ValueError(f"altitude must be one of {ALTITUDE_SOURCES} (who flies z: the "
                             f"outer loop or the inner law's own altitude channel), got "
                             f"{altitude!r}")
        self.altitude = altitude
        self.state_names = tuple(f"int_{c.state}" for c in AXES) + tuple(inner.state_names)
        inner_values = inner.gains.to_dict()
        if gains is None:
            gains = {**PositionGains().to_dict(), **inner_values}
        elif isinstance(gains, PositionGains):
            gains = {**gains.to_dict(), **inner_values}
        elif isinstance(gains, dict):
            unknown = set(gains) - set(self.gains_type.names())
            if unknown:
                raise TypeError(f"{self.gains_type.__name__} has no gain(s) {sorted(unknown)}; "
                                f"gains are {list(self.gains_type.names())}")
            gains = {**PositionGains().to_dict(), **inner_values, **gains}
        super().__init__(gains)

    # -- the contract ------------------------------------------------------------
    def idle_options(self, params) -> tuple:
        """The inner law's (:meth:`Controller.idle_options`), and the outer ``z_*`` gains
        when they were changed from their defaults but ``altitude="inner"`` leaves
        them unused.

        Parameters
        ----------
        params : QuadrotorParams
            The parameters the law believes.

        Returns
        -------
        tuple of str

        Examples
        --------
        >>> import quadctl as qc
        >>> pc = PositionController(qc.PID(), {"z_kp": 20.0}, altitude="inner")
        >>> print(pc.idle_options(qc.QuadrotorParams())[0])      # doctest: +ELLIPSIS
        PositionController(altitude='inner'): the outer gains z_kp = 20 change nothing: ...
        >>> PositionController(qc.PID(), altitude="inner").idle_options(qc.QuadrotorParams())
        ()
        """
        notes = tuple(self.inner.idle_options(params))
        if self.altitude == "inner":
            default = PositionGains()
            changed = [f"{n} = {getattr(self.gains, n):g}" for n in _Z_GAINS
                       if getattr(self.gains, n) != getattr(default, n)]
            if changed:
                notes += ((f"PositionController(altitude='inner'): the outer gains "
                           f"{', '.join(changed)} change nothing: the inner law "
                           f"{type(self.inner).__name__}'s own altitude channel flies z (tune "
                           f"its altitude gains instead, or use altitude='outer')"),)
        return notes

    @property
    def altitude_source(self) -> str:
        """Who flies the altitude (:attr:`Controller.altitude_source`): ``"outer loop"``
        or ``"inner law (<its class>)"``.

        Examples
        --------
        >>> import quadctl as qc
        >>> PositionController(qc.SlidingMode()).altitude_source
        'outer loop'
        >>> PositionController(qc.SlidingMode(), altitude="inner").altitude_source
        'inner law (SlidingMode)'
        """
        if self.altitude == "inner":
            return f"inner law ({type(self.inner).__name__})"
        return "outer loop"

    def structure_key(self):
        """The inner law's structure and the loop's options.

        Returns
        -------
        tuple

        Examples
        --------
        >>> import quadctl as qc
        >>> a = PositionController(qc.PID()).structure_key()
        >>> a == PositionController(qc.PID(), {"x_kp": 1.0}).structure_key()
        True
        >>> a == PositionController(qc.SlidingMode()).structure_key()
        False
        >>> a == PositionController(qc.PID(), altitude="inner").structure_key()
        False
        """
        key = (type(self).__module__, type(self).__qualname__, self.inner.structure_key(),
               self.tilt_max, self.min_thrust, self.thrust_guard)
        # the default's key is the key from before the option: its compiled loops still serve
        return key if self.altitude == "outer" else key + (("altitude", self.altitude),)

    def initial_state(self, x0, ref0) -> np.ndarray:
        """Integrators at zero, then the inner law's initial state.

        Parameters
        ----------
        x0 : numpy.ndarray
            Initial plant state.
        ref0 : dict
            Reference values and derivatives at ``t = 0`` (see
            :meth:`Controller.initial_state <quadctl.controllers.base.Controller.initial_state>`).

        Returns
        -------
        numpy.ndarray
        """
        return np.concatenate([np.zeros(len(AXES)),
                               np.asarray(self.inner.initial_state(x0, ref0), dtype=float)])

    def law(self, model, x, xc, ref, k, pc) -> ControlLaw:
        """The position loop and the inner law (module docstring).

        Parameters
        ----------
        model : QuadrotorModel
        x, xc : casadi.SX
            Plant state; ``[int_x, int_y, int_z, inner states...]``.
        ref : RefView
        k : casadi.SX
            ``[outer gains, inner gains]`` (:attr:`gains_type` order).
        pc : casadi.SX
            Parameters the controller believes.

        Returns
        -------
        ControlLaw
            ``u = (U1, U2, U3, U4)``; signals ``phi_d, theta_d`` and their
            derivatives ``dphi_d, ddphi_d, dtheta_d, ddtheta_d``, the
            force asked for ``F_x, F_y, F_z`` and the inner law's signals.
        """
        parts = self.derive(model, pc, k)
        fresh = [parts["x"], parts["xi"], parts["xc_inner"], ca.vec(parts["R"])]
        na = len(AXES)
        actual = [ca.vec(x), xc[0:na], xc[na:], ca.vec(reference_matrix(ref))]
        outs = [parts["u"], parts["xc_dot"]] + list(parts["signals"].values())
        subs = ca.substitute(outs, fresh, actual)
        signals = dict(zip(parts["signals"], subs[2:]))
        return ControlLaw(subs[0], subs[1], signals)

    # -- the derivation ----------------------------------------------------------------
    def derive(self, model, pc, k) -> dict:
        """The loop in fresh symbols: the steps of the module docstring.

        Parameters
        ----------
        model : QuadrotorModel
        pc, k : casadi.SX
            Believed parameters and gains.

        Returns
        -------
        dict
            ``"x", "xi", "xc_inner", "R"`` (the symbols), ``"u"``,
            ``"xc_dot"``, ``"attitude"`` (the 2 x 3 matrix of ``phi_d,
            theta_d`` and their first two derivatives), ``"U1"``, ``"F"``,
            ``"signals"``.

        Raises
        ------
        ValueError
            If the inner law uses reference derivatives the loop cannot give;
            with ``altitude="inner"``, if its ``U1`` depends on the roll or
            pitch reference rows, or if differentiating the attitude asked
            for along the flow would need the angular acceleration (the
            message names the law).
        """
        nx, na = model.nx, len(AXES)
        n_outer = len(PositionGains.names())
        xs = ca.SX.sym("x", nx)
        xi = ca.SX.sym("xi", na)
        xcin = ca.SX.sym("xc_inner", self.inner.n_states)
        Rs = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        K = self.gains_type.symbols(k)
        P = model.param_dict(pc)
        m, g = P["mass"], P["g"]
        inner_name = type(self.inner).__name__
        by_inner = self.altitude == "inner"

        pos = ca.vertcat(*[xs[c.index] for c in AXES])
        vel = ca.vertcat(*[xs[c.rate_index] for c in AXES])
        rows = [reference_row(c) for c in AXES]
        r = [ca.vertcat(*[Rs[i, o] for i in rows]) for o in range(RefView.ORDERS)]
        gv = {t: ca.vertcat(*[K[f"{c.state}_{t}"] for c in AXES]) for t in ("kp", "ki", "kd")}
        e = r[0] - pos
        a_d = r[2] + gv["kd"] * (r[1] - vel) + gv["kp"] * e + gv["ki"] * xi
        drag = ca.vertcat(*[P[f"kt_{c.state}"] * xs[c.rate_index] for c in AXES])
        F = m * a_d + drag

        # the inner law, in its own reference symbols (its attitude rows substituted below)
        Rin = ca.SX.sym("R_inner", len(REF_CHANNELS), RefView.ORDERS)
        law = self.inner.law(model, xs, xcin, RefView(Rin), k[n_outer:], pc)
        u_in = ca.vec(law.u)
        xcd_in = ca.vec(law.xc_dot) if self.inner.n_states else ca.SX(0, 1)
        att_rows = [reference_row(_ROLL), reference_row(_PITCH)]
        att_ref = ca.vertcat(*[Rin[i, o] for i in att_rows for o in range(RefView.ORDERS)])
        pending = None
        if by_inner:
            # step 0: the inner law's thrust, from the trajectory's own altitude row; it must
            # not read the roll/pitch rows, which are computed from it
            if ca.depends_on(u_in[0], att_ref):
                bad = [f"{REF_CHANNELS[i]} order {o}" for i in att_rows
                       for o in range(RefView.ORDERS) if ca.depends_on(u_in[0], Rin[i, o])]
                raise ValueError(f"altitude='inner': the inner law {inner_name}'s thrust U1 "
                                 f"depends on the roll/pitch reference rows ({', '.join(bad)}), "
                                 f"which the position loop computes from that thrust; use "
                                 f"altitude='outer' or a law whose altitude channel reads only "
                                 f"the state and the z reference")
            U1 = ca.substitute(u_in[0], ca.vec(Rin), ca.vec(Rs))
            # the vertical force that thrust gives: U1 at level attitude (module docstring)
            level = ca.substitute(U1, ca.vertcat(xs[_ROLL.index], xs[_PITCH.index]),
                                  ca.DM.zeros(2))
            Fz = ca.fmax(level, self.min_thrust * m * g)
            # the inner states' flow, with the attitude rows still unknown
            pending = ca.SX.sym("pending", att_ref.numel())
            xcd_flow = ca.substitute(ca.substitute(xcd_in, att_ref, pending),
                                     ca.vec(Rin), ca.vec(Rs))
        else:
            Fz = ca.fmax(F[2] + m * g, self.min_thrust * m * g)
        lim2 = (Fz * math.tan(self.tilt_max)) ** 2
        scale = ca.sqrt(lim2 / ca.fmax(F[0] ** 2 + F[1] ** 2, lim2))     # 1 inside the limit
        Fx, Fy = scale * F[0], scale * F[1]
        psi_r = Rs[reference_row(_YAW), 0]
        a1 = Fx * ca.cos(psi_r) + Fy * ca.sin(psi_r)
        a2 = Fx * ca.sin(psi_r) - Fy * ca.cos(psi_r)
        theta_d = ca.atan2(a1, Fz)
        phi_d = ca.atan2(a2, ca.sqrt(a1 ** 2 + Fz ** 2))
        if not by_inner:
            tilt = ca.fmax(ca.cos(xs[_ROLL.index]) * ca.cos(xs[_PITCH.index]),
                           self.thrust_guard)
            U1 = Fz / tilt

        # the flow along which the desired attitude is differentiated (under the U1 applied)
        unknown = []
        flow = [None] * nx
        for c in (_ROLL, _PITCH, _YAW):
            flow[c.index] = xs[c.rate_index]
            s = ca.SX.sym(f"d{c.rate}")
            flow[c.rate_index] = s
            unknown.append(s)
        acc = model.translational_acceleration(xs, ca.vertcat(U1, 0, 0, 0), pc)  # z, x, y
        for c in AXES:
            flow[c.index] = xs[c.rate_index]
        acc_of = {_ALT.state: acc[0], _channel("x").state: acc[1],
                  _channel("y").state: acc[2]}
        for c in AXES:
            flow[c.rate_index] = acc_of[c.state]
        for i in range(nx):
            if flow[i] is None:                         # rotor speeds of a voltage-level model
                s = ca.SX.sym(f"dx{i}")
                flow[i] = s
                unknown.append(s)
        if by_inner:                    # phi_d reads the inner law's states through its U1
            zs = ca.vertcat(xs, xi, xcin)
            zflow = ca.vertcat(*flow, e, xcd_flow)
            unknown.append(pending)
        else:
            zs = ca.vertcat(xs, xi)
            zflow = ca.vertcat(*flow, e)
        att = ca.vertcat(phi_d, theta_d)
        att1 = _flow_derivative(att, zs, zflow, Rs)
        att2 = _flow_derivative(att1, zs, zflow, Rs)
        unk = ca.vertcat(*unknown)
        if ca.depends_on(att2, unk):
            if by_inner:
                raise ValueError(f"altitude='inner': the second derivative of the attitude "
                                 f"asked for needs the angular acceleration or the attitude "
                                 f"references themselves: the inner law {inner_name}'s thrust "
                                 f"U1 (at level attitude) depends on the body rates, or on "
                                 f"states of its own that evolve with the roll/pitch "
                                 f"references; use altitude='outer'")
            raise ValueError(  # pragma: no cover - guarded by the structure above
                "the desired attitude's second derivative needs the angular "
                "acceleration: the outer law must not depend on the body rates")

        # the inner law's reference: the attitude asked for in its roll and pitch rows; its
        # altitude row the flown altitude (outer) or the trajectory's (inner)
        Rin_val = ca.SX(Rs)
        avail = np.zeros(Rs.shape, dtype=bool)
        avail[:, :] = True
        replaced = [(_ROLL, (phi_d, att1[0], att2[0])), (_PITCH, (theta_d, att1[1], att2[1]))]
        if not by_inner:
            az = acc[0]
            az1 = _flow_derivative(az, zs, zflow, Rs)
            replaced.append((_ALT, (xs[_ALT.index], xs[_ALT.rate_index], az, az1)))
        for c, cols in replaced:
            i = reference_row(c)
            for o in range(RefView.ORDERS):
                if o < len(cols):
                    Rin_val[i, o] = cols[o]
                else:
                    Rin_val[i, o] = 0
                    avail[i, o] = False
        missing = [Rin[i, o] for i, o in zip(*np.nonzero(~avail))]
        if missing and ca.depends_on(u_in, ca.vertcat(*missing)):
            bad = [f"{REF_CHANNELS[i]} order {o}" for i, o in zip(*np.nonzero(~avail))
                   if ca.depends_on(u_in, Rin[i, o])]
            raise ValueError(f"the inner law {inner_name} uses reference "
                             f"derivatives the position loop cannot give ({', '.join(bad)}): "
                             f"they need the angular acceleration, i.e. the law's own command")
        sub_in = [u_in, xcd_in] + [ca.vec(v) for v in law.signals.values()]
        sub_out = ca.substitute(sub_in, [ca.vec(Rin)], [ca.vec(Rin_val)])
        u = ca.vertcat(U1, sub_out[0][1:4])
        xc_dot = ca.vertcat(e, sub_out[1])
        signals = {"phi_d": phi_d, "theta_d": theta_d, "dphi_d": att1[0],
                   "dtheta_d": att1[1], "ddphi_d": att2[0], "ddtheta_d": att2[1],
                   "F_x": Fx, "F_y": Fy, "F_z": Fz}
        signals.update(dict(zip(law.signals, sub_out[2:])))
        return {"x": xs, "xi": xi, "xc_inner": xcin, "R": Rs, "u": u, "xc_dot": xc_dot,
                "attitude": ca.horzcat(att, att1, att2), "U1": U1,
                "F": ca.vertcat(Fx, Fy, Fz), "signals": signals}

    def attitude_function(self, model=None) -> ca.Function:
        """The desired attitude and its derivatives as a Function.

        Parameters
        ----------
        model : QuadrotorModel, optional
            Default: the wrench-level model.

        Returns
        -------
        casadi.Function
            ``attitude(x, xi, R, k, pc) -> (A, U1)`` with ``A`` the 2 x 3
            matrix ``[[phi_d, phi_d', phi_d''], [theta_d, theta_d',
            theta_d'']]`` [rad, rad/s, rad/s^2] and ``U1`` [N].  With
            ``altitude="inner"`` the thrust is the inner law's, which may read
            its own states: ``attitude(x, xi, R, k, pc, xc_inner)``.

        Examples
        --------
        >>> import numpy as np, quadctl as qc
        >>> from quadctl.controllers.base import RefView
        >>> f = PositionController(qc.PID()).attitude_function()
        >>> m = qc.QuadrotorModel()
        >>> k = PositionController(qc.PID()).gains.to_vector()
        >>> R = np.zeros((6, RefView.ORDERS))             # hover at the origin
        >>> A, U1 = f(m.hover_state(), np.zeros(3), R, k, m.params.to_vector())
        >>> float(np.abs(A.full()).max()), round(float(U1), 4)   # level, thrust = weight
        (0.0, 6.3765)
        """
        from ..model import QuadrotorModel

        if model is None:
            model = QuadrotorModel()
        k = ca.SX.sym("k", len(self.gains_type.names()))
        pc = ca.SX.sym("pc", model.np)
        parts = self.derive(model, pc, k)
        ins = [parts["x"], parts["xi"], parts["R"], k, pc]
        names = ["x", "xi", "R", "k", "pc"]
        if self.altitude == "inner":
            ins.append(parts["xc_inner"])
            names.append("xc_inner")
        return ca.Function("attitude", ins, [parts["attitude"], parts["U1"]], names,
                           ["A", "U1"])

    def __repr__(self):
        alt = "" if self.altitude == "outer" else f", altitude={self.altitude!r}"
        return (f"PositionController({self.inner!r}, tilt_max={math.degrees(self.tilt_max):g} "
                f"deg{alt})")

