r"""Nonlinear model predictive control from the model's own CasADi dynamics.

:class:`NMPC` solves, at every sample ``t_j = j T_s``, the optimal-control
problem (OCP) over a horizon of ``N`` samples

.. math::

    \min_{x_0..x_N,\; v_0..v_{N-1}} \;
        \sum_{i=0}^{N-1} \big(\|x_i - x^r_i\|_Q^2 + \|U(v_i) - U_h\|_R^2\big)
        + \|x_N - x^r_N\|_{Q_N}^2

    \text{s.t.}\quad x_0 = \hat x(t_j),\qquad
        x_{i+1} = F_{\mathrm{RK4}}(x_i, U(v_i); T_s),\qquad
        \Omega_{\min}^2 \le \Omega_h^2\, v_i \le \Omega_{\max}^2,

with

* ``x``: the 12 states of eq 3.25 (positions, Euler angles and their
  rates).  The prediction model is the **Euler chart of the model the law
  is given** (:attr:`QuadrotorModel.euler_model
  <quadctl.model.QuadrotorModel.euler_model>`, same fidelity and layout;
  the exact rigid body by default, eqs 3.31-3.35 for
  :func:`~quadctl.thesis.thesis_model`) with the wrench applied exactly
  (no motor lag in the prediction), at the parameters the controller
  believes (``pc``, ``design=`` of :func:`~quadctl.simulate`), without
  the rotors' gyroscopic torque (``Jr = 0`` in the prediction: the rotor
  speed ``sqrt(Omega^2)`` in ``Omega_r`` of eq 3.5 has an infinite
  derivative at a stopped rotor, which the QP's Jacobian cannot hold; with
  Table 3.1's ``Jr = 6e-5`` the term is a small disturbance the feedback
  absorbs);
* ``v``: the decision inputs, the four rotor-speed squares relative to
  hover, ``v = Omega^2 / Omega_h^2`` (``v = 1`` at hover), so the **rotor
  limits are bounds** ``[omega_min^2, omega_max^2] / Omega_h^2``; the
  wrench is the model's mixer ``U(v) = M Omega_h^2 v``
  (:attr:`QuadrotorModel.mixer <quadctl.model.QuadrotorModel.mixer>`,
  eqs 3.26-3.29), and ``U_h = (m g, 0, 0, 0)`` the hover wrench;
* ``F_RK4``: the classical Runge-Kutta step of ``x' = f(x, U)`` over
  ``T_s / substeps``, ``substeps`` times (**multiple shooting**: every node
  ``x_i`` is a decision variable, the dynamics are equality constraints);
* ``x^r_i``: the reference of every state at ``t_j + i T_s``: the rows
  ``phi, theta, psi, z, x, y`` of the reference and their first
  derivatives.  Inside the simulator the law sees the reference and its
  first four derivatives at ``t_j`` only (the loop's reference matrix), so
  it previews the horizon by their Taylor polynomial, ``r(t_j + tau) =
  sum_k r^(k)(t_j) tau^k / k!``; :meth:`NMPC.solve` and :meth:`NMPC.rti`
  take any sampled reference ``(12, N + 1)`` instead;
* ``Q = diag(...)``, ``R = diag(...)``, ``Q_N = terminal Q``: the weights,
  :class:`NMPCWeights`, symbolic gains like every law's (one compiled loop
  serves every weight set).

Two schemes (``scheme=``):

* ``"rti"`` (the default): the **real-time iteration** of Diehl, Bock and
  Schlöder [DBS05]_ (Diehl et al. 2002): one sequential-quadratic-programming
  step per sample, linearised at the **shifted previous solution** (the
  warm start, kept as the law's discrete state ``xc`` with the QP's
  multipliers, which start the next QP's active set), the Gauss-Newton
  Hessian (the cost is a sum of squares of affine residuals, so that is the
  cost's exact Hessian; the constraints' curvature is left out), and one
  QP: solved by the Riccati recursion of its equality-constrained form
  ([RMD17]_ ch. 8), which is its solution when no rotor limit binds
  (checked), else by CasADi's ``qrqp`` (an active-set solver that ships
  with the casadi wheel and generates C).  ``iterations`` > 1 takes more
  SQP steps per sample.  It is what runs inside the closed loop
  (:func:`~quadctl.simulate` with ``Scenario(control=DigitalLoop(rate))``:
  the loop calls the RTI Function, never inlined, only at the law's samples,
  and compiles it with CasADi's generated C inside the loop's, or runs it in
  CasADi's VM, :mod:`quadctl.simulation.rolls`) and what :meth:`NMPC.export_c`
  writes as standalone C;
* ``"full"``: the same NLP solved to convergence by IPOPT (exact Hessian)
  with the shifted previous solution as the initial guess (:meth:`NMPC.solve`).
  IPOPT cannot run inside the generated C of the compiled loop, so
  ``qc.simulate`` refuses it: :func:`quadctl.simulation.simulate_mpc` flies
  it (and the RTI too) with a Python loop over the samples, calling the
  solver and the plant's RK4 step in turn.

The decision vector is ``w = (x_0, v_0, x_1, v_1, ..., x_{N-1}, v_{N-1},
x_N)``, ``N (12 + 4) + 12`` numbers (332 for ``N = 20``); the shift drops
``(x_0, v_0)``, repeats the last input and appends ``F(x_N, v_{N-1})``
(the warm start of [DBS05]_ and [RMD17]_ ch. 8).  The same OCP written in
do-mpc [FMF23]_ (discrete model type with this RK4 map) has the same
optimum: ``tests/test_oracle_dompc.py``.

References
----------
.. [DBS05] M. Diehl, H. G. Bock, J. P. Schlöder, "A real-time iteration
   scheme for nonlinear optimization in optimal feedback control", SIAM J.
   Control Optim. 43(5):1714-1736, 2005 (and M. Diehl et al., "Real-time
   optimization and nonlinear model predictive control of processes
   governed by differential-algebraic equations", J. Process Control
   12(4):577-585, 2002).
.. [RMD17] J. B. Rawlings, D. Q. Mayne, M. M. Diehl, *Model Predictive
   Control: Theory, Computation, and Design*, 2nd ed., Nob Hill, 2017.
.. [FMF23] F. Fiedler, B. Karg, L. Lüken, D. Brandner, M. Heinlein, F.
   Brabender, S. Lucia, "do-mpc: Towards FAIR nonlinear and robust model
   predictive control", Control Engineering Practice 140:105676, 2023.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import casadi as ca

from .. import _validate as _v
from ..channels import CHANNELS as _CHANNELS
from .base import REF_CHANNELS, ControlLaw, Controller, Gains, RefView, gain

__all__ = ["NMPC", "NMPCWeights", "MPCSolution", "NX", "NU"]

NX = 12
"""States of the prediction model (eq 3.25)."""
NU = 4
"""Decision inputs per stage (rotor-speed squares relative to hover)."""
SCHEMES = ("rti", "full")

# the reference row (REF_CHANNELS index) and derivative order of each of the 12 states
_STATE_REF = tuple((REF_CHANNELS.index(c.state), order)
                   for c in sorted(_CHANNELS, key=lambda c: c.index) for order in (0, 1))


@dataclass(frozen=True)
class NMPCWeights(Gains):
    """The weights of the NMPC's tracking cost (all ``>= 0``; a ValueError names a
    negative one).  State weights ``Q`` per squared error, input weights ``R``
    per squared deviation of the wrench from hover, ``Q_N = terminal Q``.

    Attributes
    ----------
    q_xy, q_z : float
        Position error weights [1/m^2].  Defaults 60, 100.
    q_vxy, q_vz : float
        Velocity error weights [s^2/m^2].  Defaults 4, 10.
    q_tilt, q_tilt_rate : float
        Roll and pitch error [1/rad^2] and rate error [s^2/rad^2] weights.
        Defaults 1, 0.1.
    q_yaw, q_yaw_rate : float
        Yaw error and yaw-rate error weights.  Defaults 20, 1.
    r_thrust : float
        Weight of ``(U1 - m g)^2`` [1/N^2].  Default 0.5.
    r_tilt : float
        Weight of ``U2^2`` and ``U3^2`` [1/N^2].  Default 20.
    r_yaw : float
        Weight of ``U4^2`` [1/(N m)^2].  Default 500.
    terminal : float
        ``Q_N = terminal Q`` [-].  Default 10.

    Examples
    --------
    >>> float(NMPCWeights().state_weights()[6]), NMPCWeights(q_z=5).q_z
    (100.0, 5.0)
    """

    q_xy: float = gain(60.0, "x and y position error weight [1/m^2]")
    q_z: float = gain(100.0, "altitude error weight [1/m^2]")
    q_vxy: float = gain(4.0, "x and y velocity error weight [s^2/m^2]")
    q_vz: float = gain(10.0, "climb-rate error weight [s^2/m^2]")
    q_tilt: float = gain(1.0, "roll and pitch error weight [1/rad^2]")
    q_tilt_rate: float = gain(0.1, "roll and pitch rate error weight [s^2/rad^2]")
    q_yaw: float = gain(20.0, "yaw error weight [1/rad^2]")
    q_yaw_rate: float = gain(1.0, "yaw rate error weight [s^2/rad^2]")
    r_thrust: float = gain(0.5, "thrust deviation from m g weight [1/N^2]")
    r_tilt: float = gain(20.0, "U2, U3 (roll and pitch force) weight [1/N^2]")
    r_yaw: float = gain(500.0, "U4 (yaw moment) weight [1/(N m)^2]")
    terminal: float = gain(10.0, "terminal weight Q_N = terminal Q [-]")

    def __post_init__(self):
        super().__post_init__()
        for name in self.names():
            if getattr(self, name) < 0:
                raise ValueError(f"NMPCWeights.{name} must be >= 0, got {getattr(self, name)!r}")

    def state_weights(self, k=None):
        """The diagonal of ``Q`` in the order of eq 3.25.

        Parameters
        ----------
        k : array_like or casadi.SX, optional
            A gain vector in :meth:`names` order (default: these weights).

        Returns
        -------
        list
            12 entries (floats, or expressions of a symbolic ``k``).
        """
        K = self.symbols(self.to_vector() if k is None else k)
        return [K["q_tilt"], K["q_tilt_rate"], K["q_tilt"], K["q_tilt_rate"], K["q_yaw"],
                K["q_yaw_rate"], K["q_z"], K["q_vz"], K["q_xy"], K["q_vxy"], K["q_xy"],
                K["q_vxy"]]

    def input_weights(self, k=None):
        """The diagonal of ``R`` for ``U1..U4``.

        Parameters
        ----------
        k : array_like or casadi.SX, optional
            A gain vector in :meth:`names` order (default: these weights).

        Returns
        -------
        list
            4 entries.
        """
        K = self.symbols(self.to_vector() if k is None else k)
        return [K["r_thrust"], K["r_tilt"], K["r_tilt"], K["r_yaw"]]


@dataclass(frozen=True)
class MPCSolution:
    """One solve of the OCP (:meth:`NMPC.solve`, :meth:`NMPC.rti`).

    Attributes
    ----------
    u : numpy.ndarray
        The first wrench ``U1..U4`` [N, N, N, N m] (what the law applies).
    w : numpy.ndarray
        The optimal (or iterated) decision vector, ``(n_w,)``.
    X : numpy.ndarray
        Predicted states, ``(N + 1, 12)``.
    V : numpy.ndarray
        Rotor-speed squares relative to hover, ``(N, 4)``.
    U : numpy.ndarray
        The wrench of each stage, ``(N, 4)``.
    cost : float
        The OCP's cost at ``w``.
    success : bool
        The solver's verdict.
    iterations : int
        Solver iterations (IPOPT's, or the SQP steps of the RTI).
    lam_g : numpy.ndarray or None
        Multipliers of the equality constraints (IPOPT).
    lam_x : numpy.ndarray or None
        Multipliers of the bounds (IPOPT).
    lam : numpy.ndarray or None
        The RTI's QP multipliers (:attr:`NMPC.n_lam`): the next warm start's.
    """

    u: np.ndarray
    w: np.ndarray
    X: np.ndarray
    V: np.ndarray
    U: np.ndarray
    cost: float
    success: bool
    iterations: int
    lam_g: object = None
    lam_x: object = None
    lam: object = None


class NMPC(Controller):
    """Nonlinear MPC of the 12 states of eq 3.25 (see the module docstring).

    Parameters
    ----------
    gains : NMPCWeights or dict, optional
        The cost's weights.
    horizon : int
        ``N``, the number of samples predicted, ``>= 1``.  Default 20.
    rate : float
        The sample rate [Hz], ``T_s = 1 / rate``: the period of the RK4
        discretisation and of the law; the closed loop's ``DigitalLoop``
        must have the same rate.  Default 50 Hz (a 0.4 s horizon).
    scheme : {"rti", "full"}
        Real-time iteration (one QP per sample) or the NLP solved to
        convergence (IPOPT).
    iterations : int
        SQP steps per sample of the RTI (default 1).
    substeps : int
        RK4 steps per sample in the prediction (default 1).
    qp_solver : str
        CasADi conic plugin of the RTI (default ``"qrqp"``, which generates C).
    max_qp_iterations : int
        Iteration budget of ``qrqp`` (default 200).
    riccati : bool
        Solve each RTI QP first by the Riccati recursion of its equality-
        constrained form (the rotor bounds left out; ``O(N)`` in the horizon);
        when that step keeps every rotor within its limits it is the QP's
        solution (the bounds are inactive, the KKT conditions hold), and the
        QP solver runs only otherwise (a short-circuit branch of the
        generated code).  Default ``True``; ``False``: always the QP solver.

    Examples
    --------
    >>> import quadctl as qc
    >>> mpc = qc.NMPC(horizon=10, rate=50)
    >>> mpc, mpc.n_w
    (NMPC(horizon=10, rate=50 Hz, scheme='rti'), 172)
    >>> m = qc.QuadrotorModel()
    >>> sol = mpc.solve(m, m.hover_state(z=1.0)[:12], mpc.hold_reference(m.hover_state(z=1.0)))
    >>> [round(float(u), 4) + 0.0 for u in sol.u]          # the hover wrench
    [6.3765, 0.0, 0.0, 0.0]
    """

    gains_type = NMPCWeights
    output = "wrench"
    discrete_law = True
    """``law(...).xc_dot`` is the state after a sample (the shifted warm start),
    not a derivative: the closed loop takes ``xc <- xc_dot`` at the law's samples."""
    _inline_rti = False
    """Whether the RTI Function may be inlined into the SX that calls it (the closed
    loop as it was built before, which evaluated all of it, both branches of its
    Riccati/qrqp switch, at every step: ``benchmarks/bench_mpc.py``'s baseline)."""

    def __init__(self, gains=None, *, horizon: int = 20, rate: float = 50.0,
                 scheme: str = "rti", iterations: int = 1, substeps: int = 1,
                 qp_solver: str = "qrqp", max_qp_iterations: int = 200, riccati: bool = True):
        super().__init__(gains)
        self.horizon = _v.count(horizon, "NMPC.horizon", minimum=1)
        self.rate = _v.positive(rate, "NMPC.rate")
        if not math.isfinite(self.rate):
            raise ValueError(f"NMPC.rate must be a finite rate [Hz], got {rate!r}")
        self.scheme = _v.choice(scheme, "NMPC.scheme", SCHEMES)
        self.iterations = _v.count(iterations, "NMPC.iterations", minimum=1)
        self.substeps = _v.count(substeps, "NMPC.substeps", minimum=1)
        if not isinstance(qp_solver, str) or not ca.has_conic(qp_solver):
            raise ValueError(f"NMPC.qp_solver must name a CasADi conic plugin (e.g. 'qrqp'), "
                             f"got {qp_solver!r}")
        self.qp_solver = qp_solver
        self.max_qp_iterations = _v.count(max_qp_iterations, "NMPC.max_qp_iterations",
                                          minimum=1)
        if not isinstance(riccati, bool):
            raise TypeError(f"NMPC.riccati must be a bool, got {riccati!r}")
        self.riccati = riccati
        self.state_names = (tuple(f"w{i}" for i in range(self.n_w))
                            + tuple(f"lam{i}" for i in range(self.n_lam)))
        self._fn_cache = {}

    # -- sizes and layout ---------------------------------------------------
    @property
    def period(self) -> float:
        """The sample period ``T_s = 1 / rate`` [s]."""
        return 1.0 / self.rate

    @property
    def n_w(self) -> int:
        """Length of the decision vector, ``N (12 + 4) + 12``."""
        return self.horizon * (NX + NU) + NX

    @property
    def n_lam(self) -> int:
        """Length of the QP's multipliers kept for the next sample's warm start:
        one per decision variable (bounds) and one per shooting gap, ``n_w + 12 N``."""
        return self.n_w + NX * self.horizon

    def split(self, w):
        """The states and inputs of a decision vector.

        Parameters
        ----------
        w : array_like
            ``(n_w,)``.

        Returns
        -------
        X : numpy.ndarray
            ``(N + 1, 12)``.
        V : numpy.ndarray
            ``(N, 4)``, rotor-speed squares relative to hover.
        """
        w = np.asarray(w, dtype=float).ravel()
        N, S = self.horizon, NX + NU
        body = w[:N * S].reshape(N, S)
        X = np.vstack([body[:, :NX], w[N * S:][None, :]])
        return X, body[:, NX:]

    def join(self, X, V) -> np.ndarray:
        """The decision vector of states and inputs (the inverse of :meth:`split`).

        Parameters
        ----------
        X : array_like
            ``(N + 1, 12)``.
        V : array_like
            ``(N, 4)``.

        Returns
        -------
        numpy.ndarray
            ``(n_w,)``.
        """
        X, V = np.asarray(X, float), np.asarray(V, float)
        return np.concatenate([np.hstack([X[:-1], V]).ravel(), X[-1]])

    def _xs(self, w, i):
        S = NX + NU
        return w[i * S:i * S + NX]

    def _vs(self, w, i):
        S = NX + NU
        return w[i * S + NX:(i + 1) * S]

    def __repr__(self):
        extra = "" if self.iterations == 1 else f", iterations={self.iterations}"
        return (f"NMPC(horizon={self.horizon}, rate={self.rate:g} Hz, "
                f"scheme={self.scheme!r}{extra})")

    # -- the model pieces ---------------------------------------------------
    @staticmethod
    def prediction_model(model):
        """The model the NMPC predicts with: ``model``'s Euler chart (12 states),
        the wrench applied exactly (ideal actuators, no motor lag).

        Parameters
        ----------
        model : QuadrotorModel

        Returns
        -------
        QuadrotorModel
        """
        from ..model import QuadrotorModel

        if not isinstance(model, QuadrotorModel):
            raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
        opts = dict(model.options(), attitude="euler", ideal_actuators=True, motor_lag=False,
                    actuation="wrench", allocation="clip")
        return QuadrotorModel(model.params, **opts)

    def _functions(self, model):
        """The OCP's CasADi Functions for ``model`` (built once per model structure)."""
        key = model.structure_key()
        fns = self._fn_cache.get(key)
        if fns is None:
            fns = self._fn_cache[key] = self._build(model)
        return fns

    def _build(self, model) -> dict:
        pm = self.prediction_model(model)
        N, Ts, M, S = self.horizon, self.period, self.substeps, NX + NU
        nk = len(NMPCWeights.names())
        x = ca.SX.sym("x", NX)
        v = ca.SX.sym("v", NU)
        p = ca.SX.sym("pc", model.np)
        P = model.param_dict(p)
        w2h = P["mass"] * P["g"] / (4 * P["Kf"])          # hover rotor-speed square
        U = pm.mixer(w2h * v, p)
        # no rotor gyroscopic torque in the prediction (Jr = 0): its rotor speeds
        # sqrt(Omega^2) have an infinite derivative at a stopped rotor (v = 0)
        jr = model.param_names.index("Jr")
        p_pred = ca.vertcat(p[:jr], 0, p[jr + 1:])
        f = ca.Function("f", [x, v, p], [pm.f(x, U, p_pred, ca.SX.zeros(model.nd))])
        h = Ts / M
        xk = x
        for _ in range(M):
            k1 = f(xk, v, p)
            k2 = f(xk + h / 2 * k1, v, p)
            k3 = f(xk + h / 2 * k2, v, p)
            k4 = f(xk + h * k3, v, p)
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        F = ca.Function("nmpc_rk4", [x, v, p], [xk], ["x", "v", "pc"], ["x_next"])
        stage = ca.Function("nmpc_stage", [x, v, p],
                            [xk, ca.densify(ca.jacobian(xk, x)), ca.densify(ca.jacobian(xk, v))],
                            ["x", "v", "pc"], ["x_next", "A", "B"])
        wrench = ca.Function("nmpc_wrench", [v, p], [U], ["v", "pc"], ["U"])

        # -- the cost (affine residuals: its Hessian is constant) and the NLP
        w = ca.SX.sym("w", self.n_w)
        x0 = ca.SX.sym("x0", NX)
        yref = ca.SX.sym("yref", NX, N + 1)
        kk = ca.SX.sym("k", nk)
        q = ca.vertcat(*NMPCWeights().state_weights(kk))
        r = ca.vertcat(*NMPCWeights().input_weights(kk))
        Uh = ca.vertcat(P["mass"] * P["g"], 0, 0, 0)
        J = 0
        defects = []
        for i in range(N):
            xi, vi = self._xs(w, i), self._vs(w, i)
            e = xi - yref[:, i]
            du = wrench(vi, p) - Uh
            J += ca.dot(q * e, e) + ca.dot(r * du, du)
            defects.append(F(xi, vi, p) - self._xs(w, i + 1))
        eN = self._xs(w, N) - yref[:, N]
        J += kk[NMPCWeights.names().index("terminal")] * ca.dot(q * eN, eN)
        g = ca.vertcat(*defects)
        # bounds: x_0 fixed at the measured state, the rotor limits on every v_i
        lo2, hi2 = P["omega_min"] ** 2 / w2h, P["omega_max"] ** 2 / w2h
        lbw, ubw = [x0], [x0]
        for i in range(N):
            lbw.append(ca.repmat(lo2, NU, 1))
            ubw.append(ca.repmat(hi2, NU, 1))
            free = ca.inf * ca.DM.ones(NX)
            lbw.append(-free)
            ubw.append(free)
        lbw, ubw = ca.vertcat(*lbw), ca.vertcat(*ubw)
        pvec = ca.vertcat(ca.vec(yref), kk, p)
        bounds = ca.Function("nmpc_bounds", [x0, p], [lbw, ubw], ["x0", "pc"], ["lbw", "ubw"])
        cost = ca.Function("nmpc_cost", [w, yref, kk, p], [J], ["w", "yref", "k", "pc"], ["J"])
        H = ca.hessian(J, w)[0]
        cost_qp = ca.Function("nmpc_cost_qp", [w, yref, kk, p], [H, ca.gradient(J, w)],
                              ["w", "yref", "k", "pc"], ["H", "g"])
        # the dynamics' Jacobian from per-stage blocks (A_i, B_i): its pattern is
        # [A_0 B_0 -I; A_1 B_1 -I; ...], the layout hpipm expects too
        Ab = ca.SX.sym("A", NX, NX * N)
        Bb = ca.SX.sym("B", NX, NU * N)
        lin = ca.vertcat(*[ca.mtimes(Ab[:, i * NX:(i + 1) * NX], self._xs(w, i))
                           + ca.mtimes(Bb[:, i * NU:(i + 1) * NU], self._vs(w, i))
                           - self._xs(w, i + 1) for i in range(N)])
        assemble = ca.Function("nmpc_jacobian", [Ab, Bb], [ca.jacobian(lin, w)], ["A", "B"],
                               ["G"])

        # -- the RTI: at the iterate w, the QP in the step dw
        #    min 1/2 dw' H dw + grad' dw  s.t.  G dw = -g(w),  lbw <= w + dw <= ubw
        Gsp = assemble.sparsity_out(0)
        qp = ca.conic("nmpc_qp", self.qp_solver, {"h": H.sparsity(), "a": Gsp},
                      self._qp_options())
        smap = stage.map(N)
        Wm = ca.MX.sym("w", self.n_w)
        X0m = ca.MX.sym("x0", NX)
        Ym = ca.MX.sym("yref", NX, N + 1)
        Km = ca.MX.sym("k", nk)
        Pm = ca.MX.sym("pc", model.np)
        lbm, ubm = bounds(X0m, Pm)

        # the Riccati recursion of the QP without its bounds ([RMD17] sec. 8.8): exact
        # when its step keeps every v_i within the rotor limits (checked), else qrqp
        riccati = self._riccati(wrench, q, r, kk, p)

        nl = self.n_lam
        zeros_lam = ca.MX.zeros(nl)

        def sqp_step(wi, li):
            body = ca.reshape(wi[:N * S], S, N)
            Xn, A, B = smap(body[:NX, :], body[NX:, :], Pm)
            nxt = ca.horzcat(body[:NX, 1:], wi[N * S:])
            gap = Xn - nxt
            Hq, gq = cost_qp(wi, Ym, Km, Pm)
            lbx, ubx = _ordered(lbm - wi, ubm - wi)
            # qrqp's answer depends on the objective's scale (unscaled, with the cost's
            # Hessian at 8000 it has returned an infeasible step as a success): the QP
            # is solved with its objective divided by the Hessian's largest entry.  Its
            # active set starts from the previous sample's multipliers (shifted).
            scale = 1 / ca.fmax(1, ca.mmax(ca.fabs(Hq)))
            lba, uba = _ordered(-ca.vec(gap), -ca.vec(gap))
            sol = qp(h=scale * Hq, g=scale * gq, a=assemble(A, B), lba=lba, uba=uba,
                     lbx=lbx, ubx=ubx, lam_x0=li[:self.n_w], lam_a0=li[self.n_w:])
            with_qp = ca.vertcat(sol["x"], sol["lam_x"], sol["lam_a"])
            if not self.riccati:
                return wi + with_qp[:self.n_w], with_qp[self.n_w:]
            dw = riccati(X0m - wi[:NX], A, B, gap, gq, Km, Pm)
            ok = ca.logic_and(ca.logic_and(ca.mmin(dw - lbx) >= -1e-9,
                                           ca.mmax(dw - ubx) <= 1e-9),
                              ca.fabs(ca.sum1(dw)) < ca.inf)      # (mmin skips NaN)
            # short-circuit: the QP runs only when the Riccati step leaves the limits
            # (then no bound is active: zero multipliers)
            out = ca.if_else(ok, ca.vertcat(dw, zeros_lam), with_qp, True)
            return wi + out[:self.n_w], out[self.n_w:]

        def qp_data(wi):
            body = ca.reshape(wi[:N * S], S, N)
            Xn, A, B = smap(body[:NX, :], body[NX:, :], Pm)
            gap = ca.vec(Xn - ca.horzcat(body[:NX, 1:], wi[N * S:]))
            Hq, gq = cost_qp(wi, Ym, Km, Pm)
            lbx, ubx = _ordered(lbm - wi, ubm - wi)
            lba, uba = _ordered(-gap, -gap)
            return [Hq, gq, assemble(A, B), lba, uba, lbx, ubx]

        qp_fn = ca.Function("nmpc_qp_data", [X0m, Ym, Wm, Km, Pm], qp_data(Wm),
                            ["x0", "yref", "w", "k", "pc"],
                            ["h", "g", "a", "lba", "uba", "lbx", "ubx"])
        Lm = ca.MX.sym("lam", nl)
        wi, li = Wm, Lm
        for _ in range(self.iterations):
            wi, li = sqp_step(wi, li)
        # the multipliers shifted like w (the new last node's are zero)
        lam_next = ca.vertcat(li[S:N * S], li[N * S:self.n_w], li[(N - 1) * S + NX:N * S],
                              ca.MX.zeros(NX), li[self.n_w + NX:], li[nl - NX:])
        # the shift: drop (x_0, v_0), repeat the last input, append F(x_N, v_{N-1})
        vN = wi[(N - 1) * S + NX:N * S]
        xN = wi[N * S:]
        w_next = ca.vertcat(wi[S:N * S], xN, vN, F(xN, vN, Pm))
        u0 = wrench(wi[NX:NX + NU], Pm)
        shift = ca.Function("nmpc_shift", [Wm, Pm], [ca.vertcat(
            Wm[S:N * S], Wm[N * S:], Wm[(N - 1) * S + NX:N * S],
            F(Wm[N * S:], Wm[(N - 1) * S + NX:N * S], Pm))], ["w", "pc"], ["w_shifted"])
        rti = ca.Function("nmpc_rti", [X0m, Ym, Wm, Lm, Km, Pm], [u0, w_next, lam_next, wi, li],
                          ["x0", "yref", "w", "lam", "k", "pc"],
                          ["u", "w_next", "lam_next", "w_opt", "lam_opt"],
                          # called from the closed loop's SX as one call node: inlined into SX
                          # it would lose the Riccati/qrqp short circuit (an SX if_else
                          # computes both branches) and make the loop's step hundreds of
                          # thousands of SX instructions (333,211 for horizon 20)
                          {} if self._inline_rti else {"never_inline": True})
        return {"F": F, "wrench": wrench, "cost": cost, "bounds": bounds, "rti": rti,
                "shift": shift, "qp_data": qp_fn, "qp": qp,
                "g": ca.Function("nmpc_g", [w, p], [g], ["w", "pc"], ["g"]),
                "nlp": {"x": w, "p": pvec, "f": J, "g": g}, "pm": pm}

    def _riccati(self, wrench, q, r, kk, p) -> ca.Function:
        """The QP's step without the rotor bounds, by the Riccati recursion.

        ``nmpc_riccati(d0, A, B, c, grad, k, pc) -> dw``: ``Delta x_0 = d0``,
        ``Delta x_{i+1} = A_i Delta x_i + B_i Delta v_i + c_i``, the cost's
        Hessian blocks ``2 diag(q)``, ``2 M' diag(r) M`` (``M`` the mixer of
        ``v``) and ``2 terminal diag(q)``, its gradient ``grad`` at the iterate.
        """
        N = self.horizon
        S = NX + NU
        v = ca.SX.sym("v", NU)
        Mv = ca.jacobian(wrench(v, p), v)
        term = kk[NMPCWeights.names().index("terminal")]
        weights = ca.Function("nmpc_hessian_blocks", [kk, p],
                              [2 * q, 2 * term * q, 2 * ca.mtimes([Mv.T, ca.diag(r), Mv])])
        Pm = ca.SX.sym("P", NX, NX)
        pv = ca.SX.sym("p", NX)
        A = ca.SX.sym("A", NX, NX)
        B = ca.SX.sym("B", NX, NU)
        c = ca.SX.sym("c", NX)
        Qd = ca.SX.sym("Qd", NX)
        qg = ca.SX.sym("qg", NX)
        Rv = ca.SX.sym("Rv", NU, NU)
        rg = ca.SX.sym("rg", NU)
        PA, PB = ca.mtimes(Pm, A), ca.mtimes(Pm, B)
        Huu = Rv + ca.mtimes(B.T, PB)
        Hux = ca.mtimes(B.T, PA)
        t = ca.mtimes(Pm, c) + pv
        hu = rg + ca.mtimes(B.T, t)
        L = ca.solve(Huu, ca.horzcat(Hux, hu))
        K, kf = -L[:, :NX], -L[:, NX]
        Pn = ca.diag(Qd) + ca.mtimes(A.T, PA) + ca.mtimes(Hux.T, K)
        back = ca.Function("nmpc_riccati_back", [Pm, pv, A, B, c, Qd, qg, Rv, rg],
                           [0.5 * (Pn + Pn.T), qg + ca.mtimes(A.T, t) + ca.mtimes(Hux.T, kf),
                            K, kf])
        dx = ca.SX.sym("dx", NX)
        Ks = ca.SX.sym("K", NU, NX)
        ks = ca.SX.sym("kf", NU)
        dv = ca.mtimes(Ks, dx) + ks
        fwd = ca.Function("nmpc_riccati_forward", [dx, Ks, ks, A, B, c],
                          [dv, ca.mtimes(A, dx) + ca.mtimes(B, dv) + c])
        d0 = ca.MX.sym("d0", NX)
        Am = ca.MX.sym("A", NX, NX * N)
        Bm = ca.MX.sym("B", NX, NU * N)
        cm = ca.MX.sym("c", NX, N)
        gm = ca.MX.sym("grad", self.n_w)
        km = ca.MX.sym("k", kk.shape[0])
        pcm = ca.MX.sym("pc", p.shape[0])
        Qs, QN, R = weights(km, pcm)
        body = ca.reshape(gm[:N * S], S, N)
        Pc, pc_ = ca.diag(QN), gm[N * S:]
        gains = [None] * N
        for i in reversed(range(N)):
            Ai, Bi = Am[:, i * NX:(i + 1) * NX], Bm[:, i * NU:(i + 1) * NU]
            Pc, pc_, Ki, ki = back(Pc, pc_, Ai, Bi, cm[:, i], Qs, body[:NX, i], R,
                                   body[NX:, i])
            gains[i] = (Ki, ki)
        out, x = [], d0
        for i in range(N):
            Ai, Bi = Am[:, i * NX:(i + 1) * NX], Bm[:, i * NU:(i + 1) * NU]
            vi, xn = fwd(x, gains[i][0], gains[i][1], Ai, Bi, cm[:, i])
            out += [x, vi]
            x = xn
        out.append(x)
        return ca.Function("nmpc_riccati", [d0, Am, Bm, cm, gm, km, pcm], [ca.vertcat(*out)],
                           ["d0", "A", "B", "c", "grad", "k", "pc"], ["dw"])

    def _qp_options(self) -> dict:
        N = self.horizon
        if self.qp_solver == "qrqp":
            return {"print_iter": False, "print_header": False, "print_info": False,
                    "error_on_fail": False, "max_iter": self.max_qp_iterations}
        if self.qp_solver == "hpipm":
            return {"N": N, "nx": [NX] * (N + 1), "nu": [NU] * N + [0], "ng": [0] * (N + 1),
                    "error_on_fail": False, "hpipm": {"iter_max": self.max_qp_iterations}}
        return {"error_on_fail": False}

    # -- the public pieces --------------------------------------------------
    def discrete_dynamics(self, model) -> ca.Function:
        """The RK4 map ``x_next = F(x, v, pc)`` over ``T_s`` (the prediction model).

        Parameters
        ----------
        model : QuadrotorModel

        Returns
        -------
        casadi.Function
        """
        return self._functions(model)["F"]

    def rti_function(self, model) -> ca.Function:
        """The RTI step as a CasADi Function (what :meth:`export_c` writes).

        ``nmpc_rti(x0, yref, w, lam, k, pc) -> (u, w_next, lam_next, w_opt,
        lam_opt)``: the current state ``x0`` (12), the reference of the 12
        states at the ``N + 1`` nodes ``yref`` (12 x (N + 1)), the warm start
        ``w`` (the shifted previous solution) and ``lam`` (the shifted QP
        multipliers, :attr:`n_lam`), the weights ``k`` and the parameters
        ``pc``; ``u`` the first wrench, ``w_next`` and ``lam_next`` the
        shifted iterate and multipliers (the next sample's warm start),
        ``w_opt`` and ``lam_opt`` themselves.

        Parameters
        ----------
        model : QuadrotorModel

        Returns
        -------
        casadi.Function
        """
        return self._functions(model)["rti"]

    def nlp(self, model) -> dict:
        """The OCP as CasADi's NLP dict.

        Parameters
        ----------
        model : QuadrotorModel

        Returns
        -------
        dict
            ``{"x": w, "p": (vec(yref), k, pc), "f": J, "g": gaps}``: ``g = 0``
            holds the shooting gaps ``F(x_i, v_i) - x_{i+1}``; the bounds, with
            ``x_0`` fixed, come from :meth:`bounds`.
        """
        return dict(self._functions(model)["nlp"])

    def bounds(self, model, x0, params=None):
        """The decision vector's bounds: ``x_0`` fixed, the rotor limits on every ``v_i``.

        Parameters
        ----------
        model : QuadrotorModel
        x0 : array_like
            The current state (12 entries).
        params : QuadrotorParams, optional
            Default ``model.params``.

        Returns
        -------
        lbw, ubw : numpy.ndarray
            ``(n_w,)`` each.
        """
        p = model.params if params is None else params
        x0 = np.asarray(x0, dtype=float).ravel()[:NX]
        lb, ub = self._functions(model)["bounds"](x0, p.to_vector())
        return np.asarray(lb).ravel(), np.asarray(ub).ravel()

    def cost(self, model, w, yref, params=None) -> float:
        """The OCP's cost at a decision vector.

        Parameters
        ----------
        model : QuadrotorModel
        w : array_like
            ``(n_w,)``.
        yref : array_like
            ``(12, N + 1)``.
        params : QuadrotorParams, optional

        Returns
        -------
        float
        """
        p = model.params if params is None else params
        return float(self._functions(model)["cost"](np.asarray(w, float).ravel(), yref,
                                                     self.gains.to_vector(), p.to_vector()))

    def hold_reference(self, x) -> np.ndarray:
        """The reference that holds a state (its positions and yaw; zero rates and tilt).

        Parameters
        ----------
        x : array_like
            A state of eq 3.25 (12 entries; more are ignored).

        Returns
        -------
        numpy.ndarray
            ``(12, N + 1)``.
        """
        x = np.asarray(x, dtype=float).ravel()[:NX]
        ref = np.zeros(NX)
        ref[[4, 6, 8, 10]] = x[[4, 6, 8, 10]]
        return np.tile(ref[:, None], (1, self.horizon + 1))

    def trajectory_reference(self, trajectory, t0: float) -> np.ndarray:
        """The reference of a trajectory at the nodes ``t0 + i T_s``.

        Positions, yaw and their first derivatives; zero roll and pitch.

        Parameters
        ----------
        trajectory : Trajectory
            E.g. :func:`quadctl.figure_eight`.
        t0 : float
            The sample's time [s].

        Returns
        -------
        numpy.ndarray
            ``(12, N + 1)``.
        """
        ts = t0 + self.period * np.arange(self.horizon + 1)
        Y = np.zeros((NX, self.horizon + 1))
        for order in (0, 1):
            pos = np.asarray(trajectory(ts, order), dtype=float)        # (N + 1, 3)
            Y[8 + order] = pos[:, 0]
            Y[10 + order] = pos[:, 1]
            Y[6 + order] = pos[:, 2]
            Y[4 + order] = np.broadcast_to(np.asarray(trajectory.yaw(ts, order), float),
                                           ts.shape)
        return Y

    def shift(self, model, w, params=None) -> np.ndarray:
        """The next sample's warm start from a solution.

        ``(x_0, v_0)`` dropped, the last input repeated, ``F(x_N, v_{N-1})`` appended.

        Parameters
        ----------
        model : QuadrotorModel
        w : array_like
            ``(n_w,)``.
        params : QuadrotorParams, optional

        Returns
        -------
        numpy.ndarray
            ``(n_w,)``.
        """
        p = model.params if params is None else params
        return np.asarray(self._functions(model)["shift"](np.asarray(w, float).ravel(),
                                                          p.to_vector())).ravel()

    def initial_guess(self, model, x0, params=None) -> np.ndarray:
        """The warm start of a first sample: every node at ``x0``, hover inputs.

        Parameters
        ----------
        model : QuadrotorModel or None
            Unused (the guess needs no model); kept for symmetry.
        x0 : array_like
            The state (12 entries; more are ignored).
        params : QuadrotorParams, optional
            Unused.

        Returns
        -------
        numpy.ndarray
            ``(n_w,)``.
        """
        x0 = np.asarray(x0, dtype=float).ravel()[:NX]
        X = np.tile(x0, (self.horizon + 1, 1))
        V = np.ones((self.horizon, NU))
        return self.join(X, V)

    def solve(self, model, x0, yref, *, w0=None, params=None, solver: str = "ipopt",
              options=None) -> MPCSolution:
        """The OCP solved to convergence (the ``"full"`` scheme).

        Parameters
        ----------
        model : QuadrotorModel
            Gives the prediction model (:meth:`prediction_model`).
        x0 : array_like
            The current state (12 entries of eq 3.25; more are ignored).
        yref : array_like
            The reference of the 12 states at the ``N + 1`` nodes, ``(12, N + 1)``.
        w0 : array_like, optional
            Initial guess (default :meth:`initial_guess`).
        params : QuadrotorParams, optional
            What the controller believes (default ``model.params``).
        solver : {"ipopt", "sqpmethod"}
            IPOPT (exact Hessian) or CasADi's SQP method with ``qrqp``.
        options : dict, optional
            Solver options (added to quadctl's quiet, tight defaults).

        Returns
        -------
        MPCSolution
        """
        fns = self._functions(model)
        p = model.params if params is None else params
        x0 = np.asarray(x0, dtype=float).ravel()[:NX]
        yref = self._check_yref(yref)
        solver_fn = self._nlpsol(model, solver, options)
        lbw, ubw = self.bounds(model, x0, p)
        w0 = self.initial_guess(model, x0, p) if w0 is None else np.asarray(w0, float).ravel()
        pv = np.concatenate([yref.ravel(order="F"), self.gains.to_vector(), p.to_vector()])
        sol = solver_fn(x0=w0, p=pv, lbx=lbw, ubx=ubw, lbg=0, ubg=0)
        st = solver_fn.stats()
        # IPOPT relaxes the bounds by 1e-8 (relative): the optimum projected onto them
        w = np.clip(np.asarray(sol["x"]).ravel(), lbw, ubw)
        return self._solution(fns, w, p, float(sol["f"]), bool(st.get("success", False)),
                              int(st.get("iter_count", 0)), np.asarray(sol["lam_g"]).ravel(),
                              np.asarray(sol["lam_x"]).ravel())

    def _nlpsol(self, model, solver, options):
        key = ("nlpsol", model.structure_key(), solver, repr(sorted((options or {}).items())))
        fn = self._fn_cache.get(key)
        if fn is None:
            if solver == "ipopt":
                opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                        "ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-10}
            elif solver == "sqpmethod":
                opts = {"qpsol": "qrqp", "print_time": False, "print_header": False,
                        "print_iteration": False, "print_status": False, "tol_pr": 1e-10,
                        "tol_du": 1e-10, "max_iter": 200,
                        "qpsol_options": {"print_iter": False, "print_header": False,
                                          "print_info": False, "error_on_fail": False}}
            else:
                raise ValueError(f"solver must be 'ipopt' or 'sqpmethod', got {solver!r}")
            opts.update(options or {})
            fn = self._fn_cache[key] = ca.nlpsol("nmpc_nlp", solver,
                                                 self._functions(model)["nlp"], opts)
        return fn

    def rti(self, model, x0, yref, w, lam=None, *, params=None,
            shift: bool = False) -> MPCSolution:
        """One RTI step (``iterations`` SQP steps) from a warm start.

        Parameters
        ----------
        model : QuadrotorModel
        x0 : array_like
            The current state (12 entries).
        yref : array_like
            ``(12, N + 1)``.
        w : array_like
            The warm start ``(n_w,)``.
        lam : array_like, optional
            The QP multipliers of the previous sample (:attr:`n_lam`, shifted),
            which start qrqp's active set; default zeros (none active).
        params : QuadrotorParams, optional
            What the controller believes (default ``model.params``).
        shift : bool
            Return the shifted iterate in ``w`` and ``lam`` (the next sample's
            warm start).

        Returns
        -------
        MPCSolution
        """
        fns = self._functions(model)
        p = model.params if params is None else params
        x0 = np.asarray(x0, dtype=float).ravel()[:NX]
        yref = self._check_yref(yref)
        lam = np.zeros(self.n_lam) if lam is None else np.asarray(lam, float).ravel()
        u, wn, ln, wo, lo = fns["rti"](x0, yref, np.asarray(w, float).ravel(), lam,
                                       self.gains.to_vector(), p.to_vector())
        wo = np.asarray(wo).ravel()
        J = float(fns["cost"](wo, yref, self.gains.to_vector(), p.to_vector()))
        out = self._solution(fns, wo, p, J, True, self.iterations)
        new = {"lam": np.asarray(lo).ravel()}
        if shift:
            new = {"w": np.asarray(wn).ravel(), "lam": np.asarray(ln).ravel()}
        return MPCSolution(**{**out.__dict__, **new})

    def _solution(self, fns, w, p, J, ok, it, lam_g=None, lam_x=None):
        X, V = self.split(w)
        pv = p.to_vector()
        U = np.array([np.asarray(fns["wrench"](v, pv)).ravel() for v in V])
        return MPCSolution(u=U[0], w=w, X=X, V=V, U=U, cost=J, success=ok, iterations=it,
                           lam_g=lam_g, lam_x=lam_x)

    def _check_yref(self, yref):
        Y = np.asarray(yref, dtype=float)
        if Y.shape != (NX, self.horizon + 1):
            raise ValueError(f"yref must have shape (12, horizon + 1) = (12, "
                             f"{self.horizon + 1}), got {Y.shape}")
        return Y

    # -- the Controller contract -------------------------------------------
    def preview(self, ref: RefView):
        """The reference of the 12 states at the ``N + 1`` nodes, symbolic.

        From the reference and its derivatives at the sample (their Taylor
        polynomial, orders 0 to 4).

        Parameters
        ----------
        ref : RefView

        Returns
        -------
        casadi.SX
            ``(12, N + 1)``.
        """
        N, Ts = self.horizon, self.period
        cols = []
        for i in range(N + 1):
            tau = i * Ts
            col = []
            for row, order in _STATE_REF:
                ch = REF_CHANNELS[row]
                val = 0
                for kd in range(order, RefView.ORDERS):
                    val = val + ref(ch, kd) * tau ** (kd - order) / math.factorial(kd - order)
                col.append(val)
            cols.append(ca.vertcat(*col))
        return ca.horzcat(*cols)

    def law(self, model, x, xc, ref, k, pc) -> ControlLaw:
        """One RTI step, as the closed loop's law.

        Parameters
        ----------
        model, x, xc, ref, k, pc
            As :meth:`Controller.law <quadctl.controllers.base.Controller.law>`
            (``xc`` is the warm start).

        Returns
        -------
        ControlLaw
            ``u`` the first wrench; ``xc_dot`` the next warm start (the closed
            loop replaces ``xc`` by it at the law's samples: :attr:`discrete_law`).
        """
        if self.scheme != "rti":
            raise ValueError("NMPC(scheme='full') solves with IPOPT, which cannot run inside "
                             "the compiled closed loop: fly it with quadctl.simulation."
                             "simulate_mpc, or use scheme='rti' (optionally iterations > 1)")
        rti = self._functions(model)["rti"]
        u, w_next, lam_next, _, _ = rti(x[:NX], self.preview(ref), xc[:self.n_w],
                                        xc[self.n_w:], k, pc)
        return ControlLaw(u, ca.vertcat(w_next, lam_next))

    def initial_state(self, x0, ref0) -> np.ndarray:
        """The first warm start: every node at the initial state, hover inputs.

        Parameters
        ----------
        x0 : numpy.ndarray
            The initial plant state (its 12 rigid states are used).
        ref0 : dict
            The references at ``t = 0`` (unused).

        Returns
        -------
        numpy.ndarray
            ``(n_w,)``.
        """
        return np.concatenate([self.initial_guess(None, x0), np.zeros(self.n_lam)])

    def check_scenario(self, scenario) -> None:
        """A ValueError unless the scenario runs the law in a digital loop at its rate.

        Parameters
        ----------
        scenario : Scenario
        """
        loop = getattr(scenario, "control", None)
        if loop is None:
            raise ValueError(f"{self!r} runs at its own rate: give the scenario "
                             f"control=quadctl.DigitalLoop({self.rate:g}) "
                             f"(scenario.replace(control=nmpc.digital_loop()))")
        if not math.isclose(loop.rate, self.rate, rel_tol=1e-12):
            raise ValueError(f"the scenario's DigitalLoop.rate ({loop.rate:g} Hz) must be the "
                             f"NMPC's rate ({self.rate:g} Hz): its prediction steps 1/rate")

    def digital_loop(self, **options):
        """The loop this law flies in: ``DigitalLoop(self.rate, **options)``.

        Parameters
        ----------
        **options
            Other :class:`~quadctl.digital.DigitalLoop` fields (``delay``...).

        Returns
        -------
        DigitalLoop
        """
        from ..digital import DigitalLoop

        return DigitalLoop(self.rate, **options)

    def structure_key(self) -> tuple:
        return ("NMPC", self.horizon, repr(self.rate), self.scheme, self.iterations,
                self.substeps, self.qp_solver, self.max_qp_iterations, self.riccati)

    # -- code generation ----------------------------------------------------
    def export_c(self, model, directory, name: str = "nmpc_rti") -> dict:
        """Write the RTI step as standalone C (CasADi code generation, ``qrqp`` inside).

        Parameters
        ----------
        model : QuadrotorModel
        directory : path-like
            Where ``<name>.c`` and ``<name>.h`` go (created if missing).
        name : str
            The C function's name.

        Returns
        -------
        dict
            ``{"c": path, "h": path, "function": casadi.Function}``; the C
            entry point is CasADi's ``int <name>(const casadi_real** arg,
            casadi_real** res, casadi_int* iw, casadi_real* w, int mem)``
            with ``<name>_work`` giving the work sizes; inputs ``x0, yref,
            w, lam, k, pc``, outputs ``u, w_next, lam_next, w_opt, lam_opt``.
        """
        from pathlib import Path

        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        fn = self.rti_function(model)
        if name != fn.name():
            fn = ca.Function(name, fn.mx_in(), fn.call(fn.mx_in()), fn.name_in(),
                             fn.name_out())
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": True, "with_mem": False})
        cg.add(fn)
        import os

        cwd = os.getcwd()
        try:
            os.chdir(d)
            cg.generate()
        finally:
            os.chdir(cwd)
        return {"c": d / f"{name}.c", "h": d / f"{name}.h", "function": fn}


def _ordered(lo, hi):
    """Bounds a QP solver accepts whatever the state: ``lo <= hi``, ``lo < inf``,
    ``hi > -inf`` (``fmin``/``fmax`` drop a NaN, so a diverged run gives a QP whose
    answer the loop's finiteness test then rejects, instead of an exception)."""
    lo, hi = ca.fmin(lo, 1e20), ca.fmax(hi, -1e20)
    return ca.fmin(lo, hi), ca.fmax(lo, hi)
