"""What a closed-loop run returns: :class:`SimulationResult` and :class:`CostResult`.

A :class:`SimulationResult` is indexed by signal name.  Its signal names are
one list, :meth:`SimulationResult.keys`, in this order:

* ``t``: time [s];
* the plant states (``phi, dphi, ..., y, dy``, plus ``Omega1..4`` for a
  model with rotor-speed states);
* the controller's states (``int_phi``, ...);
* the controller's outputs (``U1..U4``, ``Omega1..4`` or ``v1..v4``);
* the applied wrench ``wrench_U1..4``, the actual rotor speeds
  ``Omega1_actual..4`` and the per-rotor saturation flags ``saturated1..4``;
* the references ``ref_phi, ref_theta, ref_psi, ref_z, ref_x, ref_y``;
* the disturbances ``fx, fy, fz, tx, ty, tz``.

:meth:`SimulationResult.to_dict` has exactly these keys and
``result[name]`` accepts each of them, plus the aliases of the channel
table (``result["roll"]`` is ``result["phi"]``, ``result["ref_altitude"]``
is ``result["ref_z"]``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..channels import channel as _channel
from ..channels import state_names as _state_names
from ..controllers.base import REF_CHANNELS
from ..costs import Cost
from ..model import _INPUT_NAMES, DISTURBANCE_NAMES, QUATERNION_NAMES
from ..params import PARAM_NAMES, QuadrotorParams

_THESIS_NAME = Cost.thesis().name
"""The cost a repr does not name (``cost = ...`` is eq 5.1, the thesis's)."""

__all__ = ["SimulationResult", "CostResult"]

_WRENCH = _INPUT_NAMES["wrench"]
_ROTORS = _INPUT_NAMES["rotor_speed"]
_QUATERNION = QUATERNION_NAMES


def _state_of(name: str) -> str:
    """The state name of a channel name or alias; any other name as it is."""
    try:
        return _channel(name).state
    except ValueError:
        return name


@dataclass(frozen=True, repr=False)
class SimulationResult:
    """Time histories of one closed-loop run.

    Returned by :func:`~quadctl.simulate` and :func:`~quadctl.simulate_batch`.
    Index it by signal name (``r["z"]``, ``r["roll"]``, ``r["U1"]``,
    ``r["ref_z"]``, ``r["wrench_U1"]``, ``r["fz"]``): every key of
    :meth:`to_dict` (listed by :meth:`keys`, see the module docstring) and
    the channel aliases.  Row ``i`` of every array is sample ``t[i] = i dt``:
    the state after ``i`` steps and the command, wrench, references and
    disturbance computed from it.

    Like python-control's ``TimeResponseData``, a result unpacks into time
    and outputs: ``t, y = result`` gives :attr:`t` and the controlled
    channels with time along the last axis, ``y = result.outputs.T`` of
    shape ``(len(channels), n)`` (``y[0]`` is the first of :attr:`channels`).

    Attributes
    ----------
    t : numpy.ndarray
        Time [s], shape ``(n,)``.  A diverged run stops at its last good
        sample, ``t[-1] = t_diverged - dt`` (no sample at all, ``n = 0``, if
        the first one was not good).
    x : numpy.ndarray
        Plant states, shape ``(n, nx)``, columns :attr:`state_names`.
    xc : numpy.ndarray
        Controller states, shape ``(n, nc)``, columns :attr:`controller_state_names`.
    u : numpy.ndarray
        Controller output, shape ``(n, 4)``, in the controller's ``output``
        units (the wrench ``U1..U4`` [N, N, N, N m] for the built-in laws),
        columns labelled :attr:`input_names`, the names of the controller's
        output (``U1..U4`` for a wrench, ``v1..v4`` for voltages): for a
        wrench-output controller on a rotor-speed or voltage-level model,
        ``u`` holds the wrench command, before its conversion to rotor
        speeds or voltages.
    wrench : numpy.ndarray
        Applied ``U1..U4`` after actuator limits, shape ``(n, 4)``
        [N, N, N, N m] (signals ``wrench_U1..4``).
    omega : numpy.ndarray
        Rotor speeds [rad/s], shape ``(n, 4)`` (signals ``Omega1_actual..4``).
    saturated : numpy.ndarray of bool
        Per-rotor flag, shape ``(n, 4)``: the command needed a rotor speed
        outside the feasible set (negative ``Omega^2`` or above the limit)
        (signals ``saturated1..4``).
    references : numpy.ndarray
        Reference values, shape ``(n, 6)``, columns ``phi, theta, psi, z, x, y``
        [rad, rad, rad, m, m, m] (signals ``ref_phi``...).
    disturbance : numpy.ndarray
        Disturbance force [N], torque [N m] and wind velocity [m/s], shape
        ``(n, 9)``, columns ``fx, fy, fz, tx, ty, tz, wx, wy, wz``.
    cost : float
        Running cost integrated by the RK4 steps (``inf`` if diverged; never
        NaN): the :class:`~quadctl.costs.Cost` named :attr:`cost_name`, the
        ``cost=`` of the run or else its scenario's
        :attr:`~quadctl.scenarios.Scenario.default_cost`.  The repr shows
        ``cost = ...`` for eq 5.1 and ``cost (<cost_name>) = ...`` for any
        other.
    diverged : bool
        Whether the run met a sample that was not finite or out of range
        (the finiteness rule of :mod:`quadctl.simulation`).
    t_diverged : float or None
        Time of the first bad sample [s]; ``None`` if not diverged.
    state_names : tuple of str
        Plant state names, the columns of :attr:`x` (the model's
        ``state_names``).
    controller_state_names : tuple of str
        The controller's ``state_names``, the columns of :attr:`xc`.
    input_names : tuple of str
        Names of the controller's outputs, the columns of :attr:`u`.
    params : QuadrotorParams
        The plant parameters of this run (the airframe that flew).
    label : str
        Name of the run in tables and plots (may be empty).
    scenario : str
        The scenario's name.
    controller : str
        The controller's class name.
    altitude_source : str
        Which part of the controller flew the altitude, as its
        :attr:`~quadctl.controllers.base.Controller.altitude_source` says: for a
        :class:`~quadctl.controllers.position.PositionController`, ``"outer
        loop"`` or ``"inner law (SlidingMode)"``...; empty for a law that flies
        it itself.  :func:`~quadctl.tracking.tracking_table` states it.
    cost_name : str
        The name of the :class:`~quadctl.costs.Cost` in :attr:`cost`.
    channels : tuple of str
        The controlled channels (state names; by default those of roll,
        pitch, yaw and altitude, ``("phi", "theta", "psi", "z")``): the
        columns of :attr:`outputs` and the default of :meth:`stepinfo` and
        :meth:`plot`.
    design_params : QuadrotorParams or None
        The parameters the controller was designed with (what its law
        believed: the ``design`` argument of :func:`~quadctl.simulate`, else
        the parameters of the law's own design model (``model=`` of a
        derived law), else the simulated model's); ``None`` if not recorded.  :attr:`mismatch` lists where
        they differ from :attr:`params`.
    backend : str
        What computed the run: ``"c"`` (the compiled loop) or ``"vm"``
        (CasADi's virtual machine, e.g. while the compiled loop of a new
        structure was still building); the two give the same numbers.
    quaternion : numpy.ndarray or None
        The attitude the model integrated, a unit quaternion ``qw, qx, qy,
        qz`` (body to inertial), shape ``(n, 4)`` (signals ``qw``... after
        the states): a model with ``attitude="quaternion"``; ``None`` for
        an Euler-angle model.  The Euler angles in :attr:`x` are read from
        it (roll and yaw wrap at 180 degrees; ``numpy.unwrap`` them to plot
        a flip).
    control : DigitalLoop or None
        The digital loop the law ran in (``Scenario.control``); ``None``
        for a continuous law.  :attr:`u` is then the command as applied
        (held and delayed), and the repr names the loop, the saturation and
        any chattering (:attr:`activity`).
    measurements : dict or None
        With sensors: sensor name (``"imu"``, ``"position"``,
        ``"altimeter"``) -> its held output at each sample, ``(n, k)``
        (``gyro_x..accel_z`` in rad/s and m/s^2, positions in m).
    estimate : numpy.ndarray or None
        With sensors: the estimated states of eq 3.25 the law read, ``(n,
        nx)``; :attr:`x` stays the true state, which stepinfo and the
        tracking metrics read.
    estimator : dict or None
        With sensors: the estimator's own outputs (the EKF's ``filter``
        state and ``filter_cov``, the upper triangle of its covariance) and
        ``imu_bias``, the IMU's true biases.

    Examples
    --------
    >>> import quadctl as qc
    >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0),
    ...                 label="APSO PID")
    >>> r
    <SimulationResult APSO PID on 'tilt 15 deg': 1001 samples to t = 1.000 s, cost = ...>
    >>> r.x.shape, r.controller_state_names
    ((1001, 12), ('int_phi', 'int_theta', 'int_psi', 'int_z'))
    >>> float(r.reference("altitude")[-1]), round(float(r["z"][-1]), 1), r.diverged
    (4.0, 3.9, False)
    >>> t, y = r                                   # as python-control's TimeResponseData
    >>> y.shape, bool((y[3] == r["altitude"]).all())
    ((4, 1001), True)
    >>> sorted(r.stepinfo())
    ['phi', 'psi', 'theta', 'z']
    """

    t: np.ndarray
    x: np.ndarray
    xc: np.ndarray
    u: np.ndarray
    wrench: np.ndarray
    omega: np.ndarray
    saturated: np.ndarray
    references: np.ndarray
    disturbance: np.ndarray
    cost: float
    diverged: bool
    t_diverged: float | None
    state_names: tuple
    controller_state_names: tuple
    input_names: tuple
    params: QuadrotorParams
    label: str = ""
    scenario: str = ""
    controller: str = ""
    cost_name: str = ""
    channels: tuple = _state_names()
    design_params: QuadrotorParams | None = None
    backend: str = ""
    quaternion: np.ndarray | None = None
    control: object = None
    measurements: dict | None = None
    estimate: np.ndarray | None = None
    estimator: dict | None = None
    altitude_source: str = ""

    @property
    def mismatch(self) -> dict:
        """Where the plant differs from what the controller was designed with.

        Returns
        -------
        dict
            Parameter name -> ``(plant value, design value)``, in
            :data:`~quadctl.params.PARAM_NAMES` order, for every parameter
            of :attr:`params` that differs from :attr:`design_params` (SI
            units); empty when they agree or the design is not recorded.

        Examples
        --------
        >>> import quadctl as qc
        >>> light = qc.QuadrotorParams().replace(mass=0.55)
        >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=0.1),
        ...                 params=light)
        >>> r.mismatch
        {'mass': (0.55, 0.65)}
        """
        if self.design_params is None or self.params is None:
            return {}
        a, b = self.params.to_vector(), self.design_params.to_vector()
        return {n: (float(a[i]), float(b[i])) for i, n in enumerate(PARAM_NAMES)
                if not (a[i] == b[i] or (np.isnan(a[i]) and np.isnan(b[i])))}

    # -- signals by name ------------------------------------------------------
    @cached_property
    def _columns(self) -> dict:
        """Signal name -> (array attribute, column or None), in :meth:`keys` order."""
        cols = {"t": ("t", None)}
        groups = (
            ("x", self.state_names),
            ("quaternion", () if self.quaternion is None else _QUATERNION),
            ("xc", self.controller_state_names),
            ("u", self.input_names), ("wrench", [f"wrench_{n}" for n in _WRENCH]),
            ("omega", [f"{n}_actual" for n in _ROTORS]),
            ("saturated", [f"saturated{i + 1}" for i in range(len(_ROTORS))]),
            ("references", [f"ref_{c}" for c in REF_CHANNELS]),
            ("disturbance", DISTURBANCE_NAMES))
        for attr, names in groups:
            for i, n in enumerate(names):
                cols.setdefault(n, (attr, i))
        return cols

    def keys(self) -> tuple:
        """The signal names, in :meth:`to_dict` order (see the module docstring).

        Returns
        -------
        tuple of str

        Examples
        --------
        >>> import quadctl as qc
        >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=0.1))
        >>> r.keys()[:4], r.keys()[-2:]
        (('t', 'phi', 'dphi', 'theta'), ('wy', 'wz'))
        """
        return tuple(self._columns)

    def __getitem__(self, name: str) -> np.ndarray:
        """Time series of a signal: a key of :meth:`keys` or a channel alias.

        Raises
        ------
        KeyError
            For an unknown name (the message lists the signals).
        TypeError
            For a name that is not a string.
        """
        if not isinstance(name, str):
            raise TypeError(f"a SimulationResult is indexed by signal name (a str), got "
                            f"{type(name).__name__} {name!r}; use result.x, result.u, ... "
                            f"for arrays")
        n = name
        if n not in self._columns:
            n = f"ref_{_state_of(n[len('ref_'):])}" if n.startswith("ref_") else _state_of(n)
        try:
            attr, col = self._columns[n]
        except KeyError:
            raise KeyError(f"no signal {name!r}; signals are {list(self._columns)} "
                           f"(and the channel aliases)") from None
        a = getattr(self, attr)
        return a if col is None else a[:, col]

    def __iter__(self):
        """``t, y = result``: time and the controlled channels, ``(len(channels), n)``."""
        return iter((self.t, self.outputs.T))

    def reference(self, channel: str) -> np.ndarray:
        """Reference series of a channel (``"phi"``, ``"roll"``, ``"z"``...).

        Parameters
        ----------
        channel : str
            A channel name, state name or alias of :mod:`quadctl.channels`
            (``"roll"``, ``"phi"``, ``"altitude"``, ``"x"``...).

        Returns
        -------
        numpy.ndarray
            Shape ``(n,)``, [rad] for the angles, [m] for the positions.

        Raises
        ------
        KeyError
            For an unknown channel.
        """
        c = _state_of(channel) if isinstance(channel, str) else channel
        if c not in REF_CHANNELS:
            raise KeyError(f"no reference for {channel!r}; channels are {REF_CHANNELS}")
        return self.references[:, REF_CHANNELS.index(c)]

    @property
    def saturation_fraction(self) -> float:
        """Fraction of samples in which any rotor was saturated (0 for a run
        without samples)."""
        if not len(self.t):
            return 0.0
        return float(np.mean(np.any(self.saturated, axis=1)))

    @cached_property
    def activity(self):
        """The run's :func:`~quadctl.control_activity`: total variation and sign
        changes of the wrench, saturated fraction, peak rotor speed."""
        from ..activity import control_activity

        return control_activity(self)

    @property
    def outputs(self) -> np.ndarray:
        """The controlled channels (:attr:`channels`) as ``(n, len(channels))``."""
        return np.stack([self[c] for c in self.channels], axis=1)

    def stepinfo(self, channel=None, **kw):
        """:func:`quadctl.stepinfo` of this run.

        Each channel's characteristics are measured from its first sample
        to its reference at the end of the run (by default); a diverged
        run gives NaN characteristics and ``unstable=True``.

        Parameters
        ----------
        channel : str or sequence of str, optional
            ``None``: every channel of :attr:`channels`; a state name (or
            alias ``"roll"``...): that channel; a list: those channels.
        **kw
            Passed to :func:`quadctl.stepinfo` (``yfinal``, ``yinit``,
            ``settling_threshold``, ``rise_limits``).

        Returns
        -------
        StepInfo or dict
            One :class:`~quadctl.StepInfo` for a single channel, else a
            dict channel -> StepInfo.
        """
        from ..stepresponse import stepinfo

        return stepinfo(self, channel=channel, **kw)

    def to_dict(self) -> dict:
        """Plain dict of named arrays, keys :meth:`keys` (see the module docstring).

        Returns
        -------
        dict
            Signal name -> array of shape ``(n,)``.
        """
        return {n: self[n] for n in self._columns}

    def to_pandas(self):
        """The run as a ``pandas.DataFrame`` indexed by time (columns as :meth:`to_dict`).

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        ImportError
            If pandas is not installed (it is optional).

        Examples
        --------
        >>> import quadctl as qc
        >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=0.1))
        >>> r.to_pandas()["z"].iloc[0]  # doctest: +SKIP
        3.0
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SimulationResult.to_pandas needs pandas (pip install pandas)") \
                from None
        d = self.to_dict()
        t = d.pop("t")
        return pd.DataFrame(d, index=pd.Index(t, name="t"))

    def plot(self, channels=None, ax=None, **kw):
        """Plot the controlled channels (see :func:`quadctl.plot.plot_response`).

        Parameters
        ----------
        channels : sequence of str, optional
            Default :attr:`channels` (``phi, theta, psi, z``).
        ax : sequence of matplotlib.axes.Axes, optional
            One per channel (``plot_response``'s ``axes``); created if
            omitted.
        **kw
            Passed to :func:`~quadctl.plot.plot_response` (``reference``,
            ``title``, ``layout``, ``styles``).

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import quadctl as qc
        >>> r = qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0))
        >>> fig = r.plot(channels=["phi", "z"], layout="column")
        >>> len(fig.axes)
        2
        """
        from ..plot import plot_response

        return plot_response({self.label or "run": self}, channels=channels, axes=ax, **kw)

    def __repr__(self):
        which = "" if self.cost_name in ("", _THESIS_NAME) else f" ({self.cost_name})"
        status = (f"diverged at t = {self.t_diverged:.3f} s" if self.diverged
                  else f"cost{which} = {self.cost:.4g}")
        sat = f", saturated {100 * self.saturation_fraction:.1f} % of samples" \
            if self.saturated.any() else ""
        if len(self.t) > 1 and self.activity.chattering:
            sat += f", chattering on {', '.join(self.activity.chattering)}"
        if self.control is not None:
            sat = f", {self.control!r}" + sat
        span = f"to t = {self.t[-1]:.3f} s" if len(self.t) else "(no good sample)"
        diff = self.mismatch
        units = {f.name: f.metadata.get("unit", "") for f in dataclasses.fields(QuadrotorParams)}
        mis = (", plant differs from design: " + ", ".join(
            f"{n} {p:g} {units[n]} (design {d:g})".replace("  ", " ")
            for n, (p, d) in diff.items())) if diff else ""
        return (f"<SimulationResult {self.label or self.controller!s} on {self.scenario!r}: "
                f"{len(self.t)} samples {span}, {status}{sat}{mis}>")

    def _repr_html_(self):
        return "<pre>" + repr(self).replace("<", "&lt;").replace(">", "&gt;") + "</pre>"


@dataclass(frozen=True)
class CostResult:
    """Costs of a batch run (no trajectories kept).

    Returned by :func:`~quadctl.evaluate_cost`.

    Attributes
    ----------
    cost : numpy.ndarray
        Shape ``(B,)``; ``inf`` for diverged runs.
    diverged : numpy.ndarray of bool
        Shape ``(B,)``: whether the run met a sample that was not finite or
        out of range (the finiteness rule of :mod:`quadctl.simulation`).
    t_diverged : numpy.ndarray
        Time of each run's first bad sample [s] (NaN where it did not
        diverge).
    final_state : numpy.ndarray
        Shape ``(B, nx)``.  States that neither the cost, the control law
        nor a divergence check depends on (``x, y`` and their rates for the
        attitude/altitude laws) are not integrated on this path: NaN.
    backend : str
        ``"c"`` (the compiled loop) or ``"vm"`` (CasADi's virtual machine).

    Examples
    --------
    >>> import numpy as np
    >>> c = CostResult(cost=np.array([1.0, np.inf]), diverged=np.array([False, True]),
    ...                t_diverged=np.array([np.nan, 0.25]), final_state=np.zeros((2, 12)))
    >>> c.reasons
    ['', 'unstable (t = 0.250 s)']
    """

    cost: np.ndarray
    diverged: np.ndarray
    t_diverged: np.ndarray
    final_state: np.ndarray
    backend: str = ""

    @property
    def reasons(self) -> list:
        """Why each run's cost is what it is ("" or "unstable (t = ... s)")."""
        return [f"unstable (t = {t:.3f} s)" if d else "" for d, t in
                zip(self.diverged, self.t_diverged)]

