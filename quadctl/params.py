"""Physical parameters of the quadrotor (Table 3.1 of the thesis and the
constants the thesis's equations need but its table leaves out).

All quantities are SI.  The defaults reproduce Table 3.1 except for the
motor torque constant, see :class:`QuadrotorParams` (``Kmot``).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

__all__ = ["QuadrotorParams", "PARAM_NAMES", "OMEGA_MAX_TW2", "motor_coefficients_of"]


def motor_coefficients_of(P):
    """``(r0, r1, r2, r3)`` of the motor law eq 3.24, ``Omega' = -r0 - r1 Omega
    - r2 Omega^2 + r3 v``, from a parameter mapping.

    The one place these coefficients are computed: :class:`QuadrotorParams`,
    the model's dynamics, voltage limits, hover input and command adaptation
    all call it.  Works on floats and on CasADi symbols.

    Parameters
    ----------
    P : mapping
        Parameter name -> value (at least ``Jr``, ``Ks``, ``Kmot``, ``Rmot``,
        ``Kr_motor``), e.g. ``QuadrotorModel.param_dict(p)``.

    Returns
    -------
    tuple
        ``r0 = Ks/Jr`` [rad/s^2], ``r1 = Kmot^2/(Rmot Jr)`` [1/s],
        ``r2 = Kr_motor/Jr`` [1], ``r3 = Kmot/(Rmot Jr)`` [rad/(V s^2)].

    Examples
    --------
    >>> P = dict(Jr=1.0, Ks=0.0, Kmot=2.0, Rmot=4.0, Kr_motor=0.5)
    >>> motor_coefficients_of(P)
    (0.0, 1.0, 0.5, 0.5)
    """
    J = P["Jr"]
    return (P["Ks"] / J, P["Kmot"] ** 2 / (P["Rmot"] * J), P["Kr_motor"] / J,
            P["Kmot"] / (P["Rmot"] * J))


OMEGA_MAX_TW2 = math.sqrt(2.0 * 0.650 * 9.81 / (4.0 * 3.13e-5))
"""The default rotor-speed limit [rad/s]: Table 3.1's airframe at a thrust-to-weight
ratio of 2, ``sqrt(2 m g / (4 Kf))`` = 319.16 rad/s (the thesis states no limit)."""


def _f(default, doc, unit, *, positive=False, nonnegative=False):
    return field(
        default=default,
        metadata={"doc": doc, "unit": unit, "positive": positive, "nonnegative": nonnegative},
    )


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical constants of an X-less "+" quadrotor (thesis Table 3.1).

    Every field is a float in SI units; the parameter vector handed to the
    symbolic model is ``params.to_vector()`` in the order of
    :data:`PARAM_NAMES`.

    Attributes
    ----------
    mass : float
        Total mass ``m`` [kg].  Table 3.1: 0.650.
    Ixx, Iyy, Izz : float
        Principal moments of inertia about the body axes [kg m^2].
        Table 3.1: 7.5e-3, 7.5e-3, 1.3e-2.  With the products of inertia
        they must be the inertia of a rigid body: a positive definite tensor
        whose principal moments obey the triangle inequality (the largest at
        most the sum of the other two, ``Izz <= Ixx + Iyy`` for a diagonal
        tensor; equality for a flat body).  Otherwise a ``ValueError``.
    arm_length : float
        Distance ``l`` from the centre of mass to each rotor axis [m].
        Table 3.1: 0.23.
    Jr : float
        Rotor (propeller + motor rotor) inertia about its spin axis
        [kg m^2].  Table 3.1: 6e-5.
    Kf : float
        Thrust coefficient, ``F_i = Kf Omega_i^2`` (eq 3.9) [N s^2].
        Table 3.1: 3.13e-5.
    Km : float
        Drag-moment coefficient, ``M_i = Km Omega_i^2`` (eq 3.10) [N m s^2].
        Table 3.1: 7.5e-7.
    g : float
        Gravitational acceleration [m/s^2].  9.81.
    kt_x, kt_y, kt_z : float
        Diagonal of the translational drag matrix ``Kt`` of eq 3.17,
        ``F_a = Kt r'`` [N s/m].  The thesis gives no values and its
        simulation equations (3.44) omit drag, so the default is 0.
    kr_x, kr_y, kr_z : float
        Diagonal of the rotational drag matrix ``Kr`` of eq 3.6,
        ``M_a = Kr eta'`` [N m s/rad].  Default 0 for the same reason.
    Rmot : float
        Motor armature resistance [Ohm] (eq 3.18).  Table 3.1: 0.6.
    Kmot : float
        Motor torque / back-emf constant [N m/A] (eq 3.18).  Table 3.1
        prints 5.2 N m/A, which with ``Rmot = 0.6`` and ``Jr = 6e-5`` gives a
        mechanical time constant ``Jr Rmot / Kmot^2`` of 1.3 microseconds and
        a hover voltage of about 1170 V (the back-emf ``Kmot Omega_h`` alone):
        physically impossible for a 650 g airframe.  We read the table's value as 5.2 mN m/A (5.2e-3), a
        typical value for a ~1800 rpm/V out-runner, which gives a motor time
        constant of about 0.16 s around hover and a hover voltage of about
        5.6 V.  Pass ``Kmot=5.2`` to use the table's number literally.
    Ks : float
        Constant friction torque of each motor in eq 3.22 [N m].  Not given
        by the thesis; default 0.
    Kr_motor : float
        Load-torque coefficient of each motor in eq 3.22,
        ``T_load = Kr_motor Omega^2 + Ks`` [N m s^2].  Not given by the
        thesis.  The load on a propeller motor is the propeller's drag
        moment of eq 3.10, so the default is ``Km`` (7.5e-7).
    omega_min, omega_max : float
        Rotor speed limits [rad/s].  Commanded squared speeds are clipped to
        ``[omega_min^2, omega_max^2]``.  The default ``omega_max`` is
        :data:`OMEGA_MAX_TW2` (319.16 rad/s): Table 3.1's airframe at a
        thrust-to-weight ratio of 2 (:attr:`thrust_to_weight`), since the
        thesis states no limit; ``omega_max = inf`` gives the thesis's ideal
        rotors (only a negative ``Omega^2`` is refused), as
        ``quadctl.thesis.THESIS_PARAMS`` does for the reproduction.
    Ixy, Ixz, Iyz : float
        Products of inertia: the off-diagonal entries of the inertia tensor
        :attr:`inertia` [kg m^2] (0 for the thesis's airframe, whose
        equations assume principal axes; read by ``fidelity="exact"``).  The
        tensor must be positive definite.
    tau_m : float
        First-order time constant of the rotor speed, ``Omega' = (Omega_cmd -
        Omega) / tau_m`` [s], at the wrench and rotor-speed levels (the
        voltage level has the DC-motor law instead).  0 (default): the rotors
        follow their commands instantly, as in the thesis.  A model built
        with ``tau_m > 0`` carries the rotor speeds as states.
    omega_rate_max : float
        Largest rotor acceleration of the lagged motor [rad/s^2] (``inf``:
        no rate limit).
    cd_x, cd_y, cd_z : float
        Parasitic (body) drag, ``D = -|v_a| diag(cd) v_a`` with ``v_a`` the
        air-relative velocity in body axes [N/(m/s)^2].  Used with
        ``QuadrotorModel(aerodynamics=True)``.
    k_d, k_z : float
        Rotor drag (the H-force) and induced-inflow coefficients: rotor
        ``j`` feels ``H_j = -Omega_j diag(k_d, k_d, k_z) v_j`` with ``v_j`` the
        air-relative velocity of its hub in body axes [N/((rad/s)(m/s))].
        Used with ``aerodynamics=True``.
    k_h : float
        Translational lift: each rotor's thrust grows by ``k_h (v_jx^2 +
        v_jy^2)`` [N/(m/s)^2].  Used with ``aerodynamics=True``.

    Examples
    --------
    >>> from quadctl import QuadrotorParams
    >>> p = QuadrotorParams()
    >>> round(p.hover_speed, 1)
    225.7
    >>> p.replace(mass=0.55).mass
    0.55
    """

    mass: float = _f(0.650, "total mass", "kg", positive=True)
    Ixx: float = _f(7.5e-3, "moment of inertia about body x", "kg m^2", positive=True)
    Iyy: float = _f(7.5e-3, "moment of inertia about body y", "kg m^2", positive=True)
    Izz: float = _f(1.3e-2, "moment of inertia about body z", "kg m^2", positive=True)
    arm_length: float = _f(0.23, "moment arm l", "m", positive=True)
    Jr: float = _f(6e-5, "rotor inertia", "kg m^2", nonnegative=True)
    Kf: float = _f(3.13e-5, "thrust coefficient", "N s^2", positive=True)
    Km: float = _f(7.5e-7, "drag-moment coefficient", "N m s^2", positive=True)
    g: float = _f(9.81, "gravitational acceleration", "m/s^2", nonnegative=True)
    kt_x: float = _f(0.0, "translational drag, x", "N s/m", nonnegative=True)
    kt_y: float = _f(0.0, "translational drag, y", "N s/m", nonnegative=True)
    kt_z: float = _f(0.0, "translational drag, z", "N s/m", nonnegative=True)
    kr_x: float = _f(0.0, "rotational drag, roll", "N m s/rad", nonnegative=True)
    kr_y: float = _f(0.0, "rotational drag, pitch", "N m s/rad", nonnegative=True)
    kr_z: float = _f(0.0, "rotational drag, yaw", "N m s/rad", nonnegative=True)
    Rmot: float = _f(0.6, "motor armature resistance", "Ohm", positive=True)
    Kmot: float = _f(5.2e-3, "motor torque constant", "N m/A", positive=True)
    Ks: float = _f(0.0, "motor friction torque", "N m", nonnegative=True)
    Kr_motor: float = _f(7.5e-7, "motor load-torque coefficient", "N m s^2", nonnegative=True)
    omega_min: float = _f(0.0, "minimum rotor speed", "rad/s", nonnegative=True)
    omega_max: float = _f(OMEGA_MAX_TW2, "maximum rotor speed", "rad/s", positive=True)
    Ixy: float = _f(0.0, "product of inertia xy (tensor entry)", "kg m^2")
    Ixz: float = _f(0.0, "product of inertia xz (tensor entry)", "kg m^2")
    Iyz: float = _f(0.0, "product of inertia yz (tensor entry)", "kg m^2")
    tau_m: float = _f(0.0, "rotor-speed time constant of the motors", "s", nonnegative=True)
    omega_rate_max: float = _f(math.inf, "maximum rotor acceleration", "rad/s^2", positive=True)
    cd_x: float = _f(0.0, "parasitic drag, body x", "N/(m/s)^2", nonnegative=True)
    cd_y: float = _f(0.0, "parasitic drag, body y", "N/(m/s)^2", nonnegative=True)
    cd_z: float = _f(0.0, "parasitic drag, body z", "N/(m/s)^2", nonnegative=True)
    k_d: float = _f(0.0, "rotor drag (H-force) coefficient", "N/(rad/s m/s)", nonnegative=True)
    k_z: float = _f(0.0, "rotor induced-inflow coefficient", "N/(rad/s m/s)", nonnegative=True)
    k_h: float = _f(0.0, "translational-lift coefficient", "N/(m/s)^2", nonnegative=True)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"QuadrotorParams.{f.name} must be a real number, got {v!r}")
            v = float(v)
            object.__setattr__(self, f.name, v)
            if math.isnan(v) or (math.isinf(v) and f.name not in ("omega_max", "omega_rate_max")):
                raise ValueError(f"QuadrotorParams.{f.name} must be finite, got {v!r}")
            if f.metadata["positive"] and not v > 0:
                raise ValueError(f"QuadrotorParams.{f.name} must be positive, got {v!r}")
            if f.metadata["nonnegative"] and v < 0:
                raise ValueError(f"QuadrotorParams.{f.name} must be non-negative, got {v!r}")
        J = self.inertia
        eig = np.linalg.eigvalsh(J)
        if not eig[0] > 0:
            raise ValueError(
                f"QuadrotorParams: the inertia tensor [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], "
                f"[Ixz, Iyz, Izz]] = {J.tolist()} is not positive definite (eigenvalues "
                f"{eig.tolist()})")
        tol = 1e-12 * eig[2]  # a planar body sits on the bound: Izz = Ixx + Iyy
        if eig[2] > eig[0] + eig[1] + tol:
            raise ValueError(
                f"QuadrotorParams: the principal moments of inertia {eig.tolist()} [kg m^2] "
                f"violate the triangle inequality (the largest, {eig[2]:.6g}, exceeds the sum "
                f"of the other two, {eig[0] + eig[1]:.6g}): no rigid body has them (for a "
                f"diagonal tensor: each of Ixx, Iyy, Izz at most the sum of the other two; "
                f"here Ixx={self.Ixx!r}, Iyy={self.Iyy!r}, Izz={self.Izz!r})")
        if self.omega_max <= self.omega_min:
            raise ValueError(
                f"QuadrotorParams.omega_max must exceed omega_min, got omega_max="
                f"{self.omega_max!r} <= omega_min={self.omega_min!r}"
            )
        if self.omega_max < self.hover_speed:
            warnings.warn(
                f"QuadrotorParams.omega_max = {self.omega_max:g} rad/s is below the hover speed "
                f"{self.hover_speed:g} rad/s: four rotors at full speed give "
                f"{4 * self.Kf * self.omega_max ** 2:g} N against a weight of "
                f"{self.mass * self.g:g} N, so this airframe cannot hover",
                UserWarning, stacklevel=3)

    # -- convenience -------------------------------------------------------
    def replace(self, **changes) -> "QuadrotorParams":
        """Return a copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Field names and their new values.

        Returns
        -------
        QuadrotorParams

        Examples
        --------
        >>> QuadrotorParams().replace(mass=0.6).mass
        0.6
        """
        unknown = set(changes) - set(PARAM_NAMES)
        if unknown:
            raise TypeError(f"QuadrotorParams has no field(s) {sorted(unknown)}")
        return dataclasses.replace(self, **changes)

    def to_vector(self) -> np.ndarray:
        """Parameter values as a float array in :data:`PARAM_NAMES` order.

        Returns
        -------
        numpy.ndarray
            Shape ``(len(PARAM_NAMES),)``.

        Examples
        --------
        >>> QuadrotorParams().to_vector().shape
        (32,)
        """
        return np.array([getattr(self, n) for n in PARAM_NAMES], dtype=float)

    @classmethod
    def from_vector(cls, v) -> "QuadrotorParams":
        """Inverse of :meth:`to_vector`.

        Parameters
        ----------
        v : array_like
            Values in :data:`PARAM_NAMES` order.

        Returns
        -------
        QuadrotorParams

        Examples
        --------
        >>> p = QuadrotorParams()
        >>> QuadrotorParams.from_vector(p.to_vector()) == p
        True
        """
        v = np.asarray(v, dtype=float).ravel()
        if v.size != len(PARAM_NAMES):
            raise ValueError(f"v must have {len(PARAM_NAMES)} entries, got {v.size}")
        return cls(**dict(zip(PARAM_NAMES, v.tolist())))

    @property
    def inertia(self) -> np.ndarray:
        """The inertia tensor ``[[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]`` [kg m^2]
        about the centre of mass, in body axes."""
        return np.array([[self.Ixx, self.Ixy, self.Ixz], [self.Ixy, self.Iyy, self.Iyz],
                         [self.Ixz, self.Iyz, self.Izz]])

    @property
    def thrust_to_weight(self) -> float:
        """Four rotors at ``omega_max`` against the weight, ``4 Kf omega_max^2 / (m g)``
        (``inf`` without a speed limit)."""
        return 4.0 * self.Kf * self.omega_max ** 2 / (self.mass * self.g)

    @property
    def hover_speed(self) -> float:
        """Rotor speed that holds the airframe in hover, ``sqrt(m g / (4 Kf))`` [rad/s]."""
        return math.sqrt(self.mass * self.g / (4.0 * self.Kf))

    @property
    def motor_coefficients(self) -> tuple[float, float, float, float]:
        """``(r0, r1, r2, r3)`` of the motor law eq 3.24,
        ``Omega' = -r0 - r1 Omega - r2 Omega^2 + r3 v``."""
        if self.Jr <= 0:
            raise ValueError(f"the voltage-level motor model needs Jr > 0, got Jr={self.Jr!r}")
        return motor_coefficients_of({n: getattr(self, n) for n in PARAM_NAMES})

    @property
    def motor_time_constant(self) -> float:
        """Time constant of eq 3.24 linearised about hover [s]."""
        _, r1, r2, _ = self.motor_coefficients
        return 1.0 / (r1 + 2.0 * r2 * self.hover_speed)

    def describe(self) -> str:
        """A table of every field with its unit, as Markdown.

        Returns
        -------
        str

        Examples
        --------
        >>> "arm_length" in QuadrotorParams().describe()
        True
        """
        lines = ["| parameter | value | unit | meaning |", "|---|---|---|---|"]
        for f in dataclasses.fields(self):
            lines.append(f"| {f.name} | {getattr(self, f.name):.6g} | {f.metadata['unit']} "
                         f"| {f.metadata['doc']} |")
        return "\n".join(lines)


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(QuadrotorParams))
"""Names of the parameter vector entries, in order."""
