"""Linear laws: state feedback and python-control LTI controllers in the nonlinear loop.

A controller designed on a linearization -- an LQR from ``control.lqr`` on
:func:`quadctl.linearize`, a pole placement, a dynamic compensator from
``control.ss`` -- acts on *deviations* from an operating point.
:class:`LinearController` flies it in the nonlinear simulation:

.. math::

   e = x_t - x, \\qquad \\dot x_c = A_c x_c + B_c e, \\qquad
   u = u_{op} + C_c x_c + D_c e,

where ``x`` holds the measured states (``states``, plant state names), and
the target ``x_t`` is the operating point ``x_op`` with the references of the
tracked channels put in: a channel's state (``phi``, ``z``, ...) gets the
reference value and its rate (``dphi``, ``dz``, ...) the reference's first
derivative, from the channel table :mod:`quadctl.channels`.
:class:`StateFeedback` is the static case ``u = u_op - K (x - x_t)``
(``D_c = K``, no controller states): ``K`` is exactly what ``control.lqr``
returns for ``dx' = A dx + B du``.

The matrices are **constants** of the law, not symbolic gains: its
:attr:`~quadctl.controllers.base.Controller.gains_type` has no fields, the
compiled closed loop is cached by the matrices' values (the default
:meth:`~quadctl.controllers.base.Controller.structure_key`), so a new
``K`` compiles a new loop and equal ones share it.  To tune entries of a
matrix, write a law with a :class:`~quadctl.controllers.base.Gains` class
(:doc:`/user_guide/own_law`).

Examples
--------
An LQR on the hover linearization, flown from a 15 degree tilt:

>>> import numpy as np
>>> import control as ct
>>> import quadctl as qc
>>> m = qc.QuadrotorModel()
>>> lin = qc.linearize(m, {"z": 4.0})
>>> K, _, _ = ct.lqr(lin, np.eye(12), np.eye(4))
>>> lqr = StateFeedback(K, {"z": 4.0})
>>> lqr
StateFeedback(K: 4 x 12, states phi..dy)
>>> r = qc.simulate(m, lqr, qc.Scenario.tilt(15, t_final=6.0))
>>> bool(abs(np.degrees(r["phi"][-1])) < 0.1 and abs(r["z"][-1] - 4.0) < 0.01)
True
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..channels import CHANNELS as _CHANNELS
from ..channels import channels as _resolve_channels
from .base import Controller, ControlLaw, Gains

__all__ = ["LinearController", "StateFeedback", "NoGains"]

_OUTPUTS = ("wrench", "rotor_speed", "voltage")


@dataclass(frozen=True)
class NoGains(Gains):
    """The gains of a law without symbolic gains (:class:`LinearController`): none."""


def _matrix(value, name, shape=None) -> np.ndarray:
    try:
        M = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real matrix, got {type(value).__name__}") from None
    if M.ndim == 1 and shape is not None and shape[0] == 1:
        M = M[None, :]
    if M.ndim != 2:
        raise ValueError(f"{name} must be 2-D, got shape {M.shape}")
    if shape is not None and M.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {M.shape}")
    if not np.isfinite(M).all():
        raise ValueError(f"{name} must be finite, got {M!r}")
    return M


class LinearController(Controller):
    """A linear time-invariant controller acting on state deviations (see the module docstring).

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction or tuple
        The controller, continuous time, from the error ``e = x_t - x``
        (``len(states)`` inputs) to the deviation ``u - u_op`` (4 outputs);
        or a tuple ``(A, B, C, D)`` of arrays.  A transfer function is
        realized with ``control.ss``.
    x_op : array_like or dict, optional
        Operating point of the measured states: one value per entry of
        ``states`` or a dict ``{state name: value}`` (others 0).  Default:
        zeros (hover at ``z = 0``).
    u_op : array_like or dict, optional
        Operating input at the level :attr:`output` (4 values or a dict of
        ``U1..U4``).  Default, at the wrench level: hover, ``U1 = m g``
        with the mass and ``g`` the controller believes (the ``pc`` of the
        law), ``U2 = U3 = U4 = 0``; required for other levels.
    states : sequence of str, optional
        Plant state names the controller measures, in the order of its
        inputs (channel names such as ``"roll"`` mean their state).
        Default: the input labels of ``sys`` when they are state names,
        else the 12 rigid-body states ``phi, dphi, ..., y, dy``.
    track : sequence of str, optional
        Channels whose references replace their state (and rate) in the
        target.  Default: every channel whose state is measured.  ``()``
        regulates to ``x_op`` whatever the scenario's references.
    output : {"wrench", "rotor_speed", "voltage"}
        What ``u`` is: the wrench ``U1..U4`` [N, N, N, N m] (adapted to the
        plant's actuation by the simulator) or a model actuation.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        The controller's matrices (``A`` is ``0 x 0`` for a static law).
    x_op, u_op : numpy.ndarray
        Operating point (``u_op`` is ``None`` for the symbolic hover default).
    states, track : tuple of str
        Measured states and tracked channels (state names).

    Raises
    ------
    ValueError
        Matrices of inconsistent shapes, non-finite entries, a discrete-time
        system, unknown state or channel names.
    TypeError
        ``sys`` of another type.

    Examples
    --------
    A PI on altitude only (the angles then drift, so this is a sketch):

    >>> import control as ct
    >>> pi = ct.tf([2.0, 1.0], [1.0, 0.0])          # 2 + 1/s  [N/m]
    >>> D = ct.ss(pi)
    >>> c = LinearController((D.A, D.B, [[float(D.C[0, 0])]] + [[0.0]] * 3,
    ...                       [[float(D.D[0, 0])]] + [[0.0]] * 3), states=["z"])
    >>> c.n_states, c.states, c.track
    (1, ('z',), ('z',))
    """

    gains_type = NoGains

    def __init__(self, sys, x_op=None, u_op=None, *, states=None, track=None,
                 output: str = "wrench"):
        super().__init__(None)
        A, B, C, D, labels = self._matrices(sys)
        if output not in _OUTPUTS:
            raise ValueError(f"output must be one of {_OUTPUTS}, got {output!r}")
        self.output = output
        if states is None:
            states = labels if labels is not None else _rigid_states()
        self.states = _state_list(states)
        n = len(self.states)
        if B.shape[1] != n or D.shape[1] != n:
            raise ValueError(f"the controller has {D.shape[1]} inputs but {n} measured states "
                             f"{self.states}; give states= (one per input)")
        if C.shape[0] != 4 or D.shape[0] != 4:
            raise ValueError(f"the controller must have 4 outputs (U1..U4 at the {output} "
                             f"level), got {D.shape[0]}")
        self.A, self.B, self.C, self.D = A, B, C, D
        self.x_op = _named(x_op, self.states, "x_op")
        if u_op is None:
            if output != "wrench":
                raise ValueError(f"u_op is required at the {output!r} level (the default is the "
                                 f"wrench hover U1 = m g)")
            self.u_op = None
        else:
            self.u_op = _named(u_op, ("U1", "U2", "U3", "U4"), "u_op")
        if track is None:
            track = [c.name for c in _CHANNELS if c.state in self.states]
        self.track = tuple(c.state for c in _resolve_channels(list(track)))
        missing = [s for s in self.track if s not in self.states]
        if missing:
            raise ValueError(f"track: channel state(s) {missing} are not measured "
                             f"(states are {self.states})")
        self.state_names = tuple(f"xc{i}" for i in range(A.shape[0]))

    @staticmethod
    def _matrices(sys):
        labels = None
        if isinstance(sys, tuple) and len(sys) == 4:
            D = _matrix(sys[3], "D")
            A = _matrix(sys[0], "A") if np.size(sys[0]) else np.zeros((0, 0))
            n = A.shape[0]
            if A.shape != (n, n):
                raise ValueError(f"A must be square, got shape {A.shape}")
            B = _matrix(sys[1], "B") if n else np.zeros((0, D.shape[1]))
            C = _matrix(sys[2], "C") if n else np.zeros((D.shape[0], 0))
        else:
            try:
                import control
            except ImportError:  # pragma: no cover - control is a dependency
                raise TypeError("sys must be a tuple (A, B, C, D) without python-control") from None
            if isinstance(sys, control.TransferFunction):
                sys = control.ss(sys)
            if not isinstance(sys, control.StateSpace):
                raise TypeError(f"sys must be a control.StateSpace, TransferFunction or a tuple "
                                f"(A, B, C, D), got {type(sys).__name__}")
            if sys.dt not in (0, None):
                raise ValueError(f"sys must be a continuous-time system, got dt = {sys.dt!r}")
            A, B, C, D = (np.array(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
            n = A.shape[0]
            A = A.reshape(n, n)
            B, C = B.reshape(n, D.shape[1]), C.reshape(D.shape[0], n)
            names = set(_state_names_all())
            if all(lbl in names for lbl in sys.input_labels):
                labels = list(sys.input_labels)
        n = A.shape[0]
        if B.shape != (n, D.shape[1]) or C.shape != (D.shape[0], n):
            raise ValueError(f"inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}, "
                             f"D {D.shape}")
        return A, B, C, D, labels

    # -- the Controller contract ----------------------------------------------------
    def target(self, ref):
        """The target ``x_t``: ``x_op`` with the tracked references put in.

        Parameters
        ----------
        ref : RefView
            The reference seen by the law.

        Returns
        -------
        casadi.SX
            One entry per measured state.
        """
        xt = [ca.SX(v) for v in self.x_op]
        for c in _CHANNELS:
            if c.state in self.track:
                xt[self.states.index(c.state)] = ref(c.state, 0)
                if c.rate in self.states:
                    xt[self.states.index(c.rate)] = ref(c.state, 1)
        return ca.vertcat(*xt)

    def law(self, model, x, xc, ref, k, pc):
        names = list(model.state_names)
        bad = [s for s in self.states if s not in names]
        if bad:
            raise ValueError(f"{type(self).__name__}: the model has no state(s) {bad}")
        y = ca.vertcat(*[x[names.index(s)] for s in self.states])
        e = self.target(ref) - y
        du = ca.mtimes(ca.DM(self.D), e)
        if self.n_states:
            du = du + ca.mtimes(ca.DM(self.C), xc)
            xcd = ca.mtimes(ca.DM(self.A), xc) + ca.mtimes(ca.DM(self.B), e)
        else:
            xcd = ca.SX(0, 1)
        if self.u_op is None:
            P = model.param_dict(pc)
            u_op = ca.vertcat(P["mass"] * P["g"], 0, 0, 0)
        else:
            u_op = ca.DM(self.u_op)
        return ControlLaw(u_op + du, xcd, {"e": e})

    def __repr__(self):
        s = self.states
        span = f"{s[0]}..{s[-1]}" if len(s) > 2 else ", ".join(s)
        if not self.n_states:
            return f"{type(self).__name__}(K: {self.D.shape[0]} x {self.D.shape[1]}, states {span})"
        return (f"{type(self).__name__}({self.n_states} states, "
                f"{self.D.shape[1]} inputs {span}, 4 outputs)")


class StateFeedback(LinearController):
    """Static state feedback ``u = u_op - K (x - x_t)``: an LQR or pole placement in the nonlinear loop.

    Parameters
    ----------
    K : array_like, shape (4, n)
        The gain matrix, as ``control.lqr`` or ``control.place`` return it
        for ``dx' = A dx + B du`` (so ``du = -K dx``); its rows are the
        inputs ``U1..U4`` at the :attr:`output` level, its columns the
        measured states.
    x_op, u_op, states, track, output
        As :class:`LinearController`; ``states`` defaults to the 12
        rigid-body states (``n = 12``) or, for ``n = 16``, those and the
        rotor speeds.

    Examples
    --------
    >>> import numpy as np
    >>> import control as ct
    >>> import quadctl as qc
    >>> lin = qc.linearize(qc.QuadrotorModel())
    >>> K, _, _ = ct.lqr(lin, np.eye(12), np.eye(4))
    >>> sf = StateFeedback(K)
    >>> cl = qc.closed_loop(qc.QuadrotorModel(), sf).linearize()
    >>> bool(np.allclose(np.sort_complex(cl.poles()),
    ...                  np.sort_complex(np.linalg.eigvals(lin.A - lin.B @ K))))
    True
    """

    def __init__(self, K, x_op=None, u_op=None, *, states=None, track=None,
                 output: str = "wrench"):
        K = _matrix(K, "K")
        if states is None and K.shape[1] != len(_rigid_states()):
            if K.shape[1] == len(_state_names_all()):
                states = _state_names_all()
            else:
                raise ValueError(f"K has {K.shape[1]} columns; give states= (one name per "
                                 f"column) unless it has 12 (the rigid-body states)")
        super().__init__((np.zeros((0, 0)), None, None, K), x_op, u_op, states=states,
                         track=track, output=output)

    @property
    def K(self) -> np.ndarray:
        """The gain matrix (``D`` of the linear controller)."""
        return self.D

    @classmethod
    def from_lti(cls, sys, x_op=None, u_op=None, **options):
        """A python-control system as a law: static -> :class:`StateFeedback`, else
        :class:`LinearController`.

        Parameters
        ----------
        sys : control.StateSpace or control.TransferFunction
            From the error ``e = x_t - x`` to ``u - u_op``.
        x_op, u_op, **options
            As :class:`LinearController`.

        Returns
        -------
        LinearController

        Examples
        --------
        >>> import numpy as np
        >>> import control as ct
        >>> StateFeedback.from_lti(ct.ss([], [], [], np.ones((4, 12)))).K.shape
        (4, 12)
        """
        import control

        if isinstance(sys, control.TransferFunction):
            sys = control.ss(sys)
        if isinstance(sys, control.StateSpace) and sys.nstates == 0:
            if sys.dt not in (0, None):
                raise ValueError(f"sys must be a continuous-time system, got dt = {sys.dt!r}")
            names = set(_state_names_all())
            if "states" not in options and all(lbl in names for lbl in sys.input_labels):
                options["states"] = list(sys.input_labels)
            return StateFeedback(np.array(sys.D, dtype=float), x_op, u_op, **options)
        return LinearController(sys, x_op, u_op, **options)


def _state_names_all() -> tuple:
    from ..model import STATE_NAMES

    return tuple(STATE_NAMES) + tuple(f"Omega{i}" for i in range(1, 5))


def _rigid_states() -> tuple:
    from ..model import STATE_NAMES

    return tuple(STATE_NAMES)[:12]


def _state_list(states) -> tuple:
    if isinstance(states, str):
        states = [states]
    try:
        states = list(states)
    except TypeError:
        raise TypeError(f"states must be a sequence of state names, got {states!r}") from None
    from ..channels import channel

    known = _state_names_all()
    out = []
    for s in states:
        if not isinstance(s, str):
            raise TypeError(f"states: names must be str, got {s!r}")
        if s not in known:
            try:
                s = channel(s).state
            except ValueError:
                raise ValueError(f"states: unknown state {s!r}; states are {list(known)}") from None
        if s in out:
            raise ValueError(f"states: {s!r} is given twice")
        out.append(s)
    if not out:
        raise ValueError("states must not be empty")
    return tuple(out)


def _named(value, names, argname) -> np.ndarray:
    names = list(names)
    if value is None:
        return np.zeros(len(names))
    if isinstance(value, Mapping):
        v = np.zeros(len(names))
        for k, val in value.items():
            key = k
            if k not in names:
                try:
                    from ..channels import channel

                    key = channel(k).state
                except (ValueError, TypeError):
                    key = None
            if key not in names:
                raise ValueError(f"{argname}: unknown name {k!r}; expected one of {names}")
            v[names.index(key)] = float(val)
    else:
        v = np.asarray(value, dtype=float).ravel()
        if v.size != len(names):
            raise ValueError(f"{argname} must have {len(names)} entries ({', '.join(names)}), "
                             f"got {v.size}")
    if not np.isfinite(v).all():
        raise ValueError(f"{argname} must be finite, got {v!r}")
    return v
