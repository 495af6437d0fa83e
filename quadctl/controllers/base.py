"""The controller contract.

A controller is a *symbolic law*: CasADi expressions of the plant state ``x``,
its own states ``xc`` (maybe none), the reference ``R`` (value and time
derivatives of each channel), its gains ``k`` and the model parameters it
believes in ``pc``.  It returns the control ``u = h(x, xc, R, k, pc)`` and the
controller-state derivative ``xc' = f_c(x, xc, R, k, pc)``.  Because the
gains are symbols, one compiled closed loop serves every particle of a swarm;
the same expressions are what code generation emits.

To write a controller, subclass :class:`Controller`, give it a gains
dataclass (subclass of :class:`Gains`) and implement :meth:`Controller.law`.
"""

from __future__ import annotations

import abc
import dataclasses
import enum
import functools
import itertools
import numbers
import warnings
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import casadi as ca

from ..channels import CHANNELS as _CHANNELS
from ..channels import state_name as _state_name

__all__ = ["Gains", "Controller", "ControlLaw", "REF_CHANNELS", "RefView", "gain",
           "channel_gains", "channel_name", "reference_input_names"]

REF_CHANNELS: tuple[str, ...] = tuple(c.state for c in _CHANNELS)
"""Channels a reference can be given for (state names), the rows of the
reference matrix a law sees; from :data:`quadctl.channels.CHANNELS`."""

channel_name = _state_name
"""State name of a channel (``"roll"`` -> ``"phi"``): :func:`quadctl.channels.state_name`."""


def reference_input_names() -> list[str]:
    """Names of the entries of ``vec(R)``, the flattened reference matrix.

    Column-major: the values ``ref_phi, ..., ref_y`` first, then the first
    derivatives ``ref_phi_d1, ...``, up to order ``RefView.ORDERS - 1``.

    Returns
    -------
    list of str

    Examples
    --------
    >>> reference_input_names()[:2], reference_input_names()[6]
    (['ref_phi', 'ref_theta'], 'ref_phi_d1')
    """
    return [f"ref_{c}" if o == 0 else f"ref_{c}_d{o}"
            for o in range(RefView.ORDERS) for c in REF_CHANNELS]


class RefView:
    """Symbolic reference seen by a control law.

    ``ref(channel, order)`` is the ``order``-th time derivative (0..4) of the
    channel's reference, a CasADi expression.  Orders up to 4 (the snap):
    the outer position loop (:mod:`quadctl.controllers.position`) hands its
    inner law the desired attitude with two time derivatives, and the second
    needs the position reference's fourth.
    """

    ORDERS = 5

    def __init__(self, R):
        self.R = R  # SX of shape (len(REF_CHANNELS), ORDERS)

    def __call__(self, channel: str, order: int = 0):
        return self.R[REF_CHANNELS.index(channel_name(channel)), order]


def gain(default: float, doc: str):
    """A gain field of a :class:`Gains` dataclass: its default and its meaning (with units).

    Parameters
    ----------
    default : float
        Default value.
    doc : str
        One line: what the gain is, with its unit.

    Returns
    -------
    dataclasses.Field

    Examples
    --------
    >>> gain(2.0, "roll proportional gain [N/rad]").metadata["doc"]
    'roll proportional gain [N/rad]'
    """
    return dataclasses.field(default=default, metadata={"doc": doc})


def channel_gains(terms, **channels) -> dict:
    """Field values ``{f"{channel}_{term}": value}`` from per-channel tuples.

    Parameters
    ----------
    terms : sequence of str
        Gain names within a channel, e.g. ``("kp", "ki", "kd")``.
    **channels
        Channel name -> values in ``terms`` order.

    Returns
    -------
    dict

    Examples
    --------
    >>> channel_gains(("kp", "kd"), roll=(6, 4.5))
    {'roll_kp': 6.0, 'roll_kd': 4.5}
    """
    return {f"{ch}_{t}": float(v) for ch, vals in channels.items() for t, v in zip(terms, vals)}


@dataclass(frozen=True)
class Gains:
    """Base class of a controller's gains: a frozen dataclass of floats.

    Subclasses list one float field per gain, each with a docstring-like
    ``metadata={"doc": ...}``.  Gains are handed to the compiled closed loop
    as a vector in field order.  Every value is converted to ``float`` on
    construction; a non-real (or boolean) value raises ``TypeError``, a
    non-finite one ``ValueError``.  The gains' units are those their
    subclass documents (for instance N/rad for ``PIDGains.roll_kp``).

    Examples
    --------
    >>> from quadctl import PIDGains
    >>> g = PIDGains.preset("pso")
    >>> PIDGains.names()[:3]
    ('roll_kp', 'roll_ki', 'roll_kd')
    >>> g.to_vector()[:3].tolist()
    [25.75, 0.3, 15.6]
    >>> PIDGains.from_vector(g.to_vector()) == g
    True
    """

    PRESETS: ClassVar[dict] = {}
    """Named gain sets of this class: name -> field values."""

    @classmethod
    def preset(cls, name: str):
        """One of the named gain sets in :attr:`PRESETS` (the thesis's tables).

        Parameters
        ----------
        name : str
            A key of ``PRESETS``.

        Returns
        -------
        Gains
            An instance of this class.

        Raises
        ------
        ValueError
            For an unknown name (the message lists the known ones).

        Examples
        --------
        >>> from quadctl import PIDGains
        >>> PIDGains.preset("trial_and_error").altitude_ki
        133.0
        """
        try:
            return cls(**cls.PRESETS[name])
        except KeyError:
            raise ValueError(f"unknown {cls.__name__} preset {name!r}; choose from "
                             f"{list(cls.PRESETS)}") from None

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"{type(self).__name__}.{f.name} must be a real number, got {v!r}")
            v = float(v)
            if not np.isfinite(v):
                raise ValueError(f"{type(self).__name__}.{f.name} must be finite, got {v!r}")
            object.__setattr__(self, f.name, v)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Field names, in vector order.

        Returns
        -------
        tuple of str
            The gain names, in the order of :meth:`to_vector` and of the
            compiled loop's gain vector ``k``.
        """
        return tuple(f.name for f in dataclasses.fields(cls))

    def to_vector(self) -> np.ndarray:
        """Gains as a float vector in :meth:`names` order.

        Returns
        -------
        numpy.ndarray
            Shape ``(len(names()),)``.
        """
        return np.array([getattr(self, n) for n in self.names()], dtype=float)

    @classmethod
    def from_vector(cls, v):
        """Build gains from a vector in :meth:`names` order.

        Parameters
        ----------
        v : array_like
            One value per gain, in :meth:`names` order (flattened first, so
            a ``(1, n)`` row works too), in the units the subclass documents.

        Returns
        -------
        Gains
            An instance of the class it is called on.

        Raises
        ------
        ValueError
            If ``v`` does not have one entry per gain.

        Examples
        --------
        >>> from quadctl import PIDGains
        >>> PIDGains.from_vector(range(12)).yaw_kd
        8.0
        """
        v = np.asarray(v, dtype=float).ravel()
        if v.size != len(cls.names()):
            raise ValueError(f"{cls.__name__} needs {len(cls.names())} values, got {v.size}")
        return cls(**dict(zip(cls.names(), v.tolist())))

    def replace(self, **changes):
        """Copy with some gains changed.

        Parameters
        ----------
        **changes
            Gain name -> new value (units as the field documents).

        Returns
        -------
        Gains
            A new instance of the same class; ``self`` is unchanged (frozen).

        Raises
        ------
        TypeError
            If a name is not one of :meth:`names`.

        Examples
        --------
        >>> from quadctl import PIDGains
        >>> g = PIDGains().replace(roll_kp=10)
        >>> g.roll_kp, PIDGains().roll_kp
        (10.0, 84.6)
        """
        unknown = set(changes) - set(self.names())
        if unknown:
            raise TypeError(f"{type(self).__name__} has no gain(s) {sorted(unknown)}; "
                            f"gains are {list(self.names())}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def symbols(cls, k) -> dict:
        """Name -> entry of a symbolic gain vector.

        What a :meth:`Controller.law` uses to read its gains by name.

        Parameters
        ----------
        k : casadi.SX
            Gain vector, shape ``(len(names()),)``, in :meth:`names` order
            (a numeric vector works as well).

        Returns
        -------
        dict
            Gain name -> ``k[i]``.

        Examples
        --------
        >>> import casadi as ca
        >>> from quadctl import PIDGains
        >>> PIDGains.symbols(ca.SX.sym("k", 12))["pitch_kp"]
        SX(k_3)
        """
        return {n: k[i] for i, n in enumerate(cls.names())}

    def to_dict(self) -> dict:
        """Gains as a plain dict.

        Returns
        -------
        dict
            Gain name -> float value, in :meth:`names` order.

        Examples
        --------
        >>> from quadctl import PIDGains
        >>> list(PIDGains().to_dict().items())[:2]
        [('roll_kp', 84.6), ('roll_ki', 0.49)]
        """
        return {n: getattr(self, n) for n in self.names()}


@dataclass(frozen=True)
class ControlLaw:
    """What :meth:`Controller.law` returns.

    Attributes
    ----------
    u : casadi.SX
        Control output, shape (4,), in the controller's ``output`` units.
    xc_dot : casadi.SX
        Derivative of the controller's states (shape (n_states,), may be empty).
    signals : dict
        Optional named internal signals (e.g. sliding surfaces) for inspection.
    """

    u: object
    xc_dot: object
    signals: dict = dataclasses.field(default_factory=dict)


class Controller(abc.ABC):
    """Base class of quadctl controllers (see the module docstring).

    Subclasses set the class attribute ``gains_type`` (their
    :class:`Gains` subclass), :attr:`output` and :attr:`state_names`, and
    implement :meth:`law`.  A subclass whose constructor options change the
    *structure* of the law (not only its gains) must also extend
    :meth:`structure_key`: compiled closed loops are cached by it.

    Parameters
    ----------
    gains : Gains or dict, optional
        The controller's gains: an instance of ``gains_type`` or a dict
        of its fields.  Default: ``gains_type()`` (its fields' defaults).

    Attributes
    ----------
    gains : Gains
        The current gains (:meth:`with_gains` gives a copy with others).
    output : str
        Class attribute: what :meth:`law` returns as ``u``: ``"wrench"``
        (``U1..U4`` [N, N, N, N m], which the simulator adapts to
        rotor-speed and voltage-level models) or a model actuation
        (``"rotor_speed"`` [rad/s], ``"voltage"`` [V]).
    state_names : tuple of str
        Names of the controller's own states (integrators, filters), the
        columns of ``SimulationResult.xc``; empty for a static law.

    Examples
    --------
    A PD altitude law with hover compensation (the angles are left
    uncontrolled):

    >>> from dataclasses import dataclass
    >>> import casadi as ca
    >>> import quadctl as qc
    >>> @dataclass(frozen=True)
    ... class AltGains(qc.Gains):
    ...     kp: float = 3.0   # N/m
    ...     kd: float = 2.0   # N s/m
    >>> class AltitudePD(qc.Controller):
    ...     gains_type = AltGains
    ...     def law(self, model, x, xc, ref, k, pc):
    ...         K, P = AltGains.symbols(k), model.param_dict(pc)
    ...         U1 = (P["mass"] * P["g"] + K["kp"] * (ref("z") - x[6])
    ...               + K["kd"] * (ref("z", 1) - x[7]))
    ...         return qc.ControlLaw(ca.vertcat(U1, 0, 0, 0), ca.SX(0, 1))
    >>> ctrl = AltitudePD({"kp": 4.0})
    >>> ctrl
    AltitudePD(kp=4, kd=2)
    >>> sc = qc.Scenario(x0={"z": 3.0}, references={"z": 4.0}, t_final=1.0)
    >>> r = qc.simulate(qc.QuadrotorModel(), ctrl, sc)
    >>> bool(3.0 < r["z"][-1] < 4.0), ctrl.n_states
    (True, 0)
    """

    gains_type: ClassVar[type] = Gains
    output: ClassVar[str] = "wrench"
    state_names: tuple[str, ...] = ()
    discrete_law: ClassVar[bool] = False
    """``True`` for a law whose states are discrete by nature (an MPC's warm
    start): its ``xc_dot`` is the state after a sample, which the digital loop
    takes as it is (``xc <- xc_dot``, not ``xc + T xc_dot``); such a law runs
    only in a :class:`~quadctl.digital.DigitalLoop`."""

    def __init__(self, gains=None):
        if gains is None:
            gains = self.gains_type()
        elif isinstance(gains, dict):
            gains = self.gains_type(**gains)
        if not isinstance(gains, self.gains_type):
            raise TypeError(f"gains must be a {self.gains_type.__name__} or dict, "
                            f"got {type(gains).__name__}")
        self.gains = gains

    # -- the contract -------------------------------------------------------
    @abc.abstractmethod
    def law(self, model, x, xc, ref: "RefView", k, pc) -> ControlLaw:
        """Symbolic control law.

        Parameters
        ----------
        model : QuadrotorModel
            The model the law is designed for (its symbolic building blocks).
        x : casadi.SX
            Plant state (``model.nx``).
        xc : casadi.SX
            Controller state (``len(self.state_names)``).
        ref : RefView
            Reference values and derivatives.
        k : casadi.SX
            Gain vector (``self.gains_type.names()`` order).
        pc : casadi.SX
            Model parameters as known to the controller (the design
            parameters: the model's, or ``design=`` of
            :func:`~quadctl.simulate`), which may differ from the plant's.

        Returns
        -------
        ControlLaw
        """

    @classmethod
    def preset(cls, name: str | None = None, **options):
        """This controller with one of its named gain sets (``gains_type.PRESETS``).

        Parameters
        ----------
        name : str, optional
            A key of ``gains_type.PRESETS``; default: the first one.
        **options
            Passed to the constructor.

        Returns
        -------
        Controller

        Examples
        --------
        >>> import quadctl as qc
        >>> qc.PID.preset("pso").gains.yaw_ki
        16.41
        >>> qc.SlidingMode.preset().gains.altitude_c
        600.0
        """
        names = list(cls.gains_type.PRESETS)
        if name is None:
            if not names:
                raise ValueError(f"{cls.__name__} has no named gain sets")
            name = names[0]
        return cls(gains=cls.gains_type.preset(name), **options)

    def latex(self, channel: str, **kwargs) -> str:
        r"""LaTeX of the derived command of one channel.

        For laws that expose ``expression(channel)`` (the derived
        :class:`~quadctl.SlidingMode` and :class:`~quadctl.Backstepping`);
        see :func:`quadctl.latex.to_latex`.

        Parameters
        ----------
        channel : str
            As ``expression``.
        **kwargs
            Passed to ``expression``.

        Returns
        -------
        str

        Examples
        --------
        >>> import quadctl as qc
        >>> r"\operatorname{sign}" in qc.SlidingMode().latex("yaw")
        True
        """
        expression = getattr(self, "expression", None)
        if expression is None:
            raise TypeError(f"{type(self).__name__} has no derived expression to print")
        from ..latex import to_latex

        return to_latex(expression(channel, **kwargs))

    def law_function(self, model, *, states: bool = True) -> ca.Function:
        """The law as a CasADi Function, what code generation emits.

        Parameters
        ----------
        model : QuadrotorModel
            The model the law is designed for.
        states : bool
            ``True``: ``law(x, xc, R, k, pc) -> (u, xc_dot)``; ``False`` (a
            law without controller states): ``law(x, R, k, pc) -> u``.

        Returns
        -------
        casadi.Function
            ``R`` is the reference matrix (channels ``REF_CHANNELS`` x
            derivative orders 0..4).

        Examples
        --------
        >>> import quadctl as qc
        >>> f = qc.PID().law_function(qc.QuadrotorModel())
        >>> f.name_in(), f.name_out()
        (['x', 'xc', 'R', 'k', 'pc'], ['u', 'xc_dot'])
        """
        x = ca.SX.sym("x", model.nx)
        xc = ca.SX.sym("xc", self.n_states)
        R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        k = ca.SX.sym("k", len(self.gains_type.names()))
        pc = ca.SX.sym("pc", model.np)
        law = self.law(model, x, xc, RefView(R), k, pc)
        if not states:
            if self.n_states:
                raise ValueError(f"{type(self).__name__} has controller states "
                                 f"{self.state_names}: use states=True")
            return ca.Function("law", [x, R, k, pc], [ca.vec(law.u)], ["x", "R", "k", "pc"], ["u"])
        xcd = ca.vec(law.xc_dot) if self.n_states else ca.SX(0, 1)
        return ca.Function("law", [x, xc, R, k, pc], [ca.vec(law.u), xcd],
                           ["x", "xc", "R", "k", "pc"], ["u", "xc_dot"])

    def as_iosystem(self, model, *, design=None, params=None, name=None):
        """This law as a python-control ``NonlinearIOSystem``.

        So a quadctl law can be ``control.interconnect``-ed with
        :meth:`QuadrotorModel.as_iosystem <quadctl.model.QuadrotorModel.as_iosystem>`
        and python-control blocks (filters, delays, estimators).

        Parameters
        ----------
        model : QuadrotorModel
            The plant the law drives.  A wrench law driving a rotor-speed or
            voltage-level model outputs that model's input
            (:meth:`~quadctl.model.QuadrotorModel.adapt_command`).
        design : QuadrotorParams, optional
            The parameters the law believes, its design (default: the
            model's), as ``design=`` of :func:`~quadctl.simulate`.
        params : QuadrotorParams, optional
            The older name of ``design`` (give one of the two).
        name : str, optional
            System name (default: the class name, lowercase).

        Returns
        -------
        control.NonlinearIOSystem
            States :attr:`state_names` (none for a static law; python-control
            then calls them ``states=0``); inputs the plant states
            (``model.state_names``) followed by the reference entries
            :func:`reference_input_names` (``ref_phi, ..., ref_phi_d1, ...``);
            outputs the model's input names (``U1..U4`` at the wrench
            level); ``params`` the gains (``control.input_output_response(...,
            params={"roll_kp": 10})`` changes one without rebuilding).

        Examples
        --------
        >>> import quadctl as qc
        >>> m = qc.QuadrotorModel()
        >>> sys = qc.PID().as_iosystem(m)
        >>> sys.nstates, sys.ninputs, sys.output_labels
        (4, 42, ['U1', 'U2', 'U3', 'U4'])
        >>> sys.input_labels[12], sys.input_labels[18]
        ('ref_phi', 'ref_phi_d1')
        """
        from ..model import QuadrotorModel

        if not isinstance(model, QuadrotorModel):
            raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
        arg = "design"
        if params is not None:
            if design is not None:
                raise TypeError("give design= or its older name params=, not both")
            design, arg = params, "params"
        params = model.params if design is None else design
        if not hasattr(params, "to_vector") or not hasattr(params, "replace"):
            raise TypeError(f"{arg} must be a QuadrotorParams or None, got "
                            f"{type(params).__name__}")
        pc_val = params.to_vector()
        nx, nc = model.nx, self.n_states
        x = ca.SX.sym("x", nx)
        xc = ca.SX.sym("xc", nc)
        R = ca.SX.sym("R", len(REF_CHANNELS), RefView.ORDERS)
        k = ca.SX.sym("k", len(self.gains_type.names()))
        pc = ca.SX.sym("pc", model.np)
        law = self.law(model, x, xc, RefView(R), k, pc)
        u = model.adapt_command(ca.vec(law.u), self.output, pc)
        xcd = ca.vec(law.xc_dot) if nc else ca.SX(0, 1)
        from .._iosys import nlsys

        inp = ca.SX.sym("inp", nx + R.numel())
        xu = ca.substitute(ca.vertcat(u, xcd), ca.vertcat(x, ca.vec(R), pc),
                           ca.vertcat(inp, ca.DM(pc_val)))
        g = ca.Function("qc_controller_io", [xc, inp, k], [xu[4:], xu[:4]])
        inputs = list(model.state_names) + reference_input_names()
        return nlsys(g, states=list(self.state_names), inputs=inputs,
                     outputs=list(model.input_names),
                     params=[(self.gains_type.names(), self.gains.to_vector())],
                     name=name or type(self).__name__.lower())

    def initial_state(self, x0, ref0) -> np.ndarray:
        """Initial controller state (zeros by default).

        Called by the simulator for every run before the first step;
        override it to start filters or observers at a consistent value.

        Parameters
        ----------
        x0 : numpy.ndarray
            Initial plant state, shape ``(model.nx,)``, in the order of
            ``model.state_names`` (angles in rad, positions in m).
        ref0 : dict
            Reference channel (``"phi", "theta", "psi", "z", "x", "y"``) ->
            tuple of its value and first four time derivatives at
            ``t = 0`` (rad or m, then per s, s^2, s^3, s^4).

        Returns
        -------
        numpy.ndarray
            Shape ``(n_states,)``.
        """
        return np.zeros(len(self.state_names))

    def check_scenario(self, scenario) -> None:
        """Raise a ValueError if the law cannot run in ``scenario`` (called before a
        closed loop is built; the default accepts every scenario).

        Parameters
        ----------
        scenario : Scenario
        """

    def idle_options(self, params) -> tuple:
        """The options of this law that change nothing for a law that believes ``params``
        (a sentence each; :func:`~quadctl.simulate` and the campaigns warn of them).

        Parameters
        ----------
        params : QuadrotorParams
            What the law believes (its design parameters).

        Returns
        -------
        tuple of str
            Empty by default.
        """
        return ()

    def structure_key(self) -> tuple:
        """Everything that changes the law's *structure* (not its gains).

        Compiled closed loops are cached by this key, so two controllers
        with equal keys must build the same expressions (for any gains).

        The default is safe for any subclass: the class's module and
        qualified name, and the instance's attributes (its ``__dict__``
        without ``gains`` and without memo caches: attributes named
        ``*_cache`` and values of ``functools.cached_property``) keyed *by
        value* -- numbers by type and ``repr``, strings, ``None``, numpy
        arrays by dtype, shape and bytes, tuples, lists, dicts and sets
        element-wise, dataclasses (e.g. :class:`~quadctl.QuadrotorParams`)
        field by field, a :class:`~quadctl.QuadrotorModel` by its structure
        and parameters, a controller by its key and gains, any other object
        with a ``structure_key()`` by that.  So constructor arguments a law
        keeps as attributes (a matrix ``K``, an option) are part of the key
        without any code.  An attribute that cannot be keyed by value (a
        function, an open file, ...) is keyed by its identity (a serial
        number no later object can reuse), and a ``UserWarning``, once per
        class, says that each such instance compiles its own loop; to share
        loops then, override this method and return a tuple of what
        determines the expressions (``super().structure_key() + (...)``
        still holds the identity).

        Returns
        -------
        tuple
            Hashable.

        Examples
        --------
        >>> import numpy as np
        >>> import quadctl as qc
        >>> class Hold(qc.Controller):
        ...     def __init__(self, K, gains=None):
        ...         super().__init__(gains)
        ...         self.K = np.asarray(K, dtype=float)
        ...     def law(self, model, x, xc, ref, k, pc):
        ...         raise NotImplementedError
        >>> Hold([[1.0, 2.0]]).structure_key() == Hold([[1.0, 2.0]]).structure_key()
        True
        >>> Hold([[1.0, 2.0]]).structure_key() == Hold([[1.0, 3.0]]).structure_key()
        False
        """
        cls = type(self)
        state = {k: v for k, v in vars(self).items()
                 if k != "gains" and not k.endswith("_cache")
                 and not isinstance(getattr(cls, k, None), functools.cached_property)}
        return (type(self).__module__, type(self).__qualname__, _value_key(state, self))

    @property
    def altitude_source(self) -> str:
        """Which part of a composite law flies the altitude, for results and tables.

        Empty for a law that flies its altitude itself (nothing to say);
        :class:`~quadctl.controllers.position.PositionController` says
        ``"outer loop"`` or ``"inner law (<class>)"`` (its ``altitude``
        option).  Recorded as :attr:`SimulationResult.altitude_source
        <quadctl.simulation.SimulationResult.altitude_source>`.

        Returns
        -------
        str
        """
        return ""

    # -- conveniences -------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of controller states, ``len(state_names)``."""
        return len(self.state_names)

    def with_gains(self, gains=None, **changes):
        """Copy of this controller with other gains.

        Parameters
        ----------
        gains : Gains or dict, optional
            Complete new gains.
        **changes
            Individual gains to change.

        Returns
        -------
        Controller
        """
        import copy

        new = copy.copy(self)
        g = self.gains if gains is None else (
            self.gains_type(**gains) if isinstance(gains, dict) else gains)
        if not isinstance(g, self.gains_type):
            raise TypeError(f"gains must be a {self.gains_type.__name__}")
        new.gains = g.replace(**changes) if changes else g
        return new

    def __repr__(self):
        g = ", ".join(f"{k}={v:g}" for k, v in self.gains.to_dict().items())
        return f"{type(self).__name__}({g})"

    def _repr_html_(self):
        return "<pre>" + repr(self) + "</pre>"


# -----------------------------------------------------------------------------
# keys by value (the default structure key)
# -----------------------------------------------------------------------------
_IDENTITY_KEYS: dict = {}
"""id -> (a reference to the object, its serial): objects keyed by identity.
The serial, not the id, goes into the key, and a dead (weak) reference gets
a new serial, so a key is never reused by another object at the same
address; objects without weak references are kept alive instead."""
_IDENTITY_SERIAL = itertools.count()
_WARNED: set = set()


def _identity_key(obj, owner) -> tuple:
    entry = _IDENTITY_KEYS.get(id(obj))
    if entry is None or entry[0]() is not obj:
        try:
            ref = weakref.ref(obj)
        except TypeError:
            ref = (lambda o: lambda: o)(obj)          # strong: the id stays taken
        entry = _IDENTITY_KEYS[id(obj)] = (ref, next(_IDENTITY_SERIAL))
    cls = type(owner)
    if owner is not None and cls not in _WARNED:
        _WARNED.add(cls)
        warnings.warn(
            f"{cls.__qualname__}.structure_key: the attribute value {type(obj).__name__} "
            f"cannot be compared by value, so every {cls.__qualname__} instance holding one "
            f"compiles its own closed loop; override structure_key() to return what "
            f"determines the law's expressions", UserWarning, stacklevel=4)
    return ("id", type(obj).__qualname__, entry[1])


def _value_key(obj, owner=None):
    """A hashable key equal for equal values (see :meth:`Controller.structure_key`)."""
    if obj is None or isinstance(obj, (str, bytes)):
        return obj
    if isinstance(obj, (bool, np.bool_)):
        return ("bool", bool(obj))
    if isinstance(obj, numbers.Integral):
        return ("int", int(obj))
    if isinstance(obj, (numbers.Real, numbers.Complex)):
        return (type(obj).__name__, repr(obj))
    if isinstance(obj, np.ndarray):
        if obj.dtype == object:
            return ("object-array", obj.shape, tuple(_value_key(v, owner) for v in obj.flat))
        return ("array", obj.dtype.str, obj.shape, np.ascontiguousarray(obj).tobytes())
    if isinstance(obj, ca.DM):
        return ("DM", obj.shape, np.asarray(obj, dtype=float).tobytes())
    if isinstance(obj, enum.Enum):
        return ("enum", type(obj).__qualname__, obj.name)
    if isinstance(obj, (tuple, list)):
        return (type(obj).__name__, tuple(_value_key(v, owner) for v in obj))
    if isinstance(obj, Mapping):
        items = [(_value_key(k, owner), _value_key(v, owner)) for k, v in obj.items()]
        return ("dict", tuple(sorted(items, key=repr)))
    if isinstance(obj, (set, frozenset)):
        return ("set", tuple(sorted((_value_key(v, owner) for v in obj), key=repr)))
    if isinstance(obj, type):
        return ("type", obj.__module__, obj.__qualname__)
    if dataclasses.is_dataclass(obj):
        return ("dataclass", type(obj).__module__, type(obj).__qualname__,
                tuple((f.name, _value_key(getattr(obj, f.name), owner))
                      for f in dataclasses.fields(obj)))
    from ..model import QuadrotorModel

    if isinstance(obj, QuadrotorModel):
        return (obj.structure_key(), _value_key(obj.params, owner))
    if obj is owner:
        return ("self",)
    if isinstance(obj, Controller):      # a law inside a law: its structure and its gains
        return ("controller", obj.structure_key(), _value_key(obj.gains, owner))
    key = getattr(obj, "structure_key", None)
    if callable(key):
        return ("structure_key", type(obj).__module__, type(obj).__qualname__, key())
    return _identity_key(obj, owner)
