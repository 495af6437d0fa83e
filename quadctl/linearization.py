"""Linearizations of the symbolic model, channel transfer functions and a
python-control view of the nonlinear model.

Everything here is derived from the CasADi model :attr:`QuadrotorModel.f`:

* :func:`linearize` evaluates CasADi's exact (algorithmic) ``jacobian`` of
  ``f(x, u, p, d)`` at an operating point -- no finite differences -- and
  returns a labelled :class:`control.StateSpace`;
* :func:`channel_tf` extracts one input/output channel of that
  linearization and reduces it to a minimal realization (an orthogonal
  controllability/observability staircase, since python-control's
  ``StateSpace.minreal`` needs slycot), then to a
  :class:`control.TransferFunction` cleaned with ``control.minreal``;
* :func:`as_iosystem` (re-exported from :mod:`quadctl.model`) wraps the
  CasADi Function as a :class:`control.NonlinearIOSystem` so that
  ``control.linearize``, ``control.input_output_response`` and
  ``control.interconnect`` work on it.

The closed loop of a model and a controller is linearized by
:meth:`quadctl.simulation.ClosedLoop.linearize`.

At hover (``psi = 0``) the channels are the textbook double integrators::

    phi / U2   = (l / Ixx) / s^2        theta / U3 = (l / Iyy) / s^2
    psi / U4   = (1 / Izz) / s^2        z / U1     = (1 / m)   / s^2
    x / U3     = g (l / Iyy) / s^4      y / U2     = -g (l / Ixx) / s^4

(``x'' = g theta`` and ``y'' = -g phi`` in quadctl's z-up frame).
"""

from __future__ import annotations

import math

import numpy as np

from ._validate import named_vector as _vector
from ._validate import real as _real
from .channels import CHANNELS as _CHANNELS
from .channels import channel as _channel
from .model import QuadrotorModel, as_iosystem
from .params import PARAM_NAMES, QuadrotorParams

__all__ = ["linearize", "channel_tf", "as_iosystem"]


# ----------------------------------------------------------------------------
# input checking
# ----------------------------------------------------------------------------
def _check_model(model) -> QuadrotorModel:
    if not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
    return model


def _params(model: QuadrotorModel, params):
    """(QuadrotorParams or None, parameter vector) of a ``params`` argument."""
    if params is None:
        return model.params, model.params.to_vector()
    if isinstance(params, QuadrotorParams):
        return params, params.to_vector()
    v = _vector(params, model.params.to_vector(), PARAM_NAMES, "params")
    return QuadrotorParams.from_vector(v), v


def _check_finite(matrices, row_names, what: str) -> None:
    """``ValueError`` naming the first non-finite entry of a Jacobian.

    A Jacobian with NaN or inf is never handed on: it means the operating
    point is outside where the model is differentiable (e.g. a tilt of 90
    degrees), and every later step (poles, minimal realizations, SVDs)
    would fail far from the cause or silently return nonsense.
    """
    for name, M, cols in matrices:
        bad = ~np.isfinite(M)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"{what}: the Jacobian {name} is not finite at this operating point "
                f"({int(bad.sum())} entries; d {row_names[i]}' / d {cols[j]} is "
                f"{float(M[i, j])!r}); choose an operating point where the model is "
                f"differentiable")


def _operating_point(model, x_op, u_op, params, d_op):
    pobj, p = _params(model, params)
    x = _vector(x_op, model.hover_state(0.0, params=pobj), model.state_names, "x_op")
    u = _vector(u_op, model.hover_input(pobj), model.input_names, "u_op")
    d = _vector(d_op, np.zeros(model.nd), model.disturbance_names, "d_op")
    return x, u, p, d


# ----------------------------------------------------------------------------
# linearize
# ----------------------------------------------------------------------------
def linearize(model, x_op=None, u_op=None, params=None, *, d_op=None, outputs=None,
              disturbances: bool = False):
    """Linearize the nonlinear model at an operating point (exact Jacobians).

    ``A = df/dx`` and ``B = df/du`` are CasADi's algorithmic derivatives of
    the model's ``f(x, u, p, d)``, evaluated at the operating point; the
    result is ``dx' = A dx + B du`` in deviation variables.  The operating
    point need not be an equilibrium (the constant term ``f(x_op, u_op)`` is
    then simply dropped, as in any Jacobian linearization).

    Parameters
    ----------
    model : QuadrotorModel
    x_op : array_like or dict, optional
        Operating state, ``model.nx`` entries in ``model.state_names`` order,
        or a dict ``{state name: value}`` overriding the default.  Default:
        hover at ``z = 0`` (``model.hover_state()``).
    u_op : array_like or dict, optional
        Operating input in the model's actuation units.  Default:
        ``model.hover_input()`` (for the given ``params``).
    params : QuadrotorParams or array_like, optional
        Plant parameters.  Default: the model's nominal parameters.
    d_op : array_like or dict, optional
        Operating disturbance (force [N], torque [N m]).  Default: zeros.
    outputs : sequence of str, optional
        State names to output (``y = C x`` selects them).  Default: all
        states.
    disturbances : bool
        Also return the disturbance inputs ``fx .. tz`` (after the
        actuation inputs).

    Returns
    -------
    control.StateSpace
        States ``model.state_names``, inputs ``model.input_names`` (plus the
        disturbance names), outputs the selected state names, ``D = 0``.

    Raises
    ------
    ValueError
        An operating point of the wrong length, with an unknown name or a
        non-finite entry (the message names the argument), an unknown
        output name, or a Jacobian with a non-finite entry there (the
        message names it).
    TypeError
        ``model`` is not a :class:`QuadrotorModel`.

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.linearization import linearize
    >>> sys = linearize(qc.QuadrotorModel())
    >>> sys.nstates, sys.ninputs, sys.noutputs
    (12, 4, 12)
    >>> p = qc.QuadrotorParams()
    >>> bool(abs(sys.B[1, 1] - p.arm_length / p.Ixx) < 1e-12)   # phi'' = (l / Ixx) U2
    True
    >>> round(float(sys.A[9, 2]), 2)                              # x'' = g theta
    9.81
    """
    model = _check_model(model)
    if not isinstance(disturbances, bool):
        raise TypeError(f"disturbances must be a bool, got {disturbances!r}")
    x, u, p, d = _operating_point(model, x_op, u_op, params, d_op)
    A, B, Bd = (np.array(M, dtype=float) for M in model.jacobians(x, u, p, d))
    names = list(model.state_names)
    _check_finite([("A", A, names), ("B", B, list(model.input_names)),
                   ("Bd", Bd, list(model.disturbance_names))], names, "linearize")
    if outputs is None:
        out = names
    else:
        if isinstance(outputs, str):
            outputs = [outputs]
        out = list(outputs)
        for o in out:
            if o not in names:
                raise ValueError(f"outputs: unknown state {o!r}; states are {names}")
    C = np.zeros((len(out), model.nx))
    for i, o in enumerate(out):
        C[i, names.index(o)] = 1.0
    inputs = list(model.input_names)
    if disturbances:
        B = np.hstack([B, Bd])
        inputs += list(model.disturbance_names)
    import control

    return control.ss(A, B, C, np.zeros((len(out), len(inputs))), states=names, inputs=inputs,
                      outputs=out, name="quadrotor_lin")


# ----------------------------------------------------------------------------
# minimal realization and transfer functions
# ----------------------------------------------------------------------------
def _reachable_basis(A, B, rtol):
    """Orthonormal basis of the reachable subspace of (A, B) (staircase)."""
    n = A.shape[0]
    V = np.zeros((n, 0))
    W = np.asarray(B, float)
    scale = max(np.linalg.norm(A, 2), np.linalg.norm(B, 2), 1e-300)
    for _ in range(n):
        for _ in range(2):  # re-orthogonalize for numerical safety
            W = W - V @ (V.T @ W)
        if W.size == 0:
            break
        U, s, _ = np.linalg.svd(W, full_matrices=False)
        r = int(np.sum(s > rtol * scale))
        if r == 0:
            break
        Vn = U[:, :r]
        V = np.hstack([V, Vn])
        if V.shape[1] >= n:
            break
        W = A @ Vn
    return V


def _minimal(A, B, C, rtol=1e-9):
    """Controllable and observable part of (A, B, C) by orthogonal projection."""
    V = _reachable_basis(A, B, rtol)
    A1, B1, C1 = V.T @ A @ V, V.T @ B, C @ V
    W = _reachable_basis(A1.T, C1.T, rtol)
    return W.T @ A1 @ W, W.T @ B1, C1 @ W


def _siso_tf_coefficients(A, B, C, D, rtol=1e-9):
    """Numerator and denominator of ``C (sI - A)^-1 B + D`` (Faddeev-LeVerrier).

    Coefficients below ``rtol`` times their natural scale
    (``|A|^k`` for the denominator, ``|C||A|^(k-1)|B|`` for the numerator)
    are round-off and set to zero.
    """
    n = A.shape[0]
    den = np.zeros(n + 1)
    den[0] = 1.0
    raw = np.zeros(n + 1)
    M = np.zeros((n, n))
    a = max(np.linalg.norm(A, 2), 1e-300)
    cb = max(np.linalg.norm(C) * np.linalg.norm(B), 1e-300)
    for k in range(1, n + 1):
        M = A @ M + den[k - 1] * np.eye(n)
        raw[k] = (C @ M @ B).item()
        den[k] = -np.trace(A @ M) / k
    for k in range(1, n + 1):
        if abs(den[k]) < rtol * a**k:
            den[k] = 0.0
        if abs(raw[k]) < rtol * cb * a ** (k - 1):
            raw[k] = 0.0
    num = raw + float(D) * den
    return num, den


def _tf_channel(name):
    """The :class:`~quadctl.channels.Channel` of a ``channel_tf`` channel argument."""
    try:
        return _channel(name)
    except (TypeError, ValueError):
        raise ValueError(f"channel must be one of {[c.name for c in _CHANNELS]} (or a state "
                         f"name or alias of quadctl.channels), got {name!r}") from None


def channel_tf(model, channel: str, x_op=None, u_op=None, params=None, *, tol: float = 1e-9):
    """Transfer function of one channel of the linearized model, minimal.

    Parameters
    ----------
    model : QuadrotorModel
        A wrench-level model (``actuation="wrench"``): the channels are
        defined from the inputs ``U1..U4``.
    channel : {"roll", "pitch", "yaw", "altitude", "x", "y"}
        ``"roll"`` (alias ``"phi"``): ``phi / U2``; ``"pitch"``
        (``"theta"``): ``theta / U3``; ``"yaw"`` (``"psi"``): ``psi / U4``;
        ``"altitude"`` (``"z"``): ``z / U1``; ``"x"``: ``x / U3`` (through
        the tilt, ``x'' = g theta`` at hover); ``"y"``: ``y / U2``
        (``y'' = -g phi``).
    x_op, u_op, params
        Operating point, as :func:`linearize` (default: hover).
    tol : float
        Relative tolerance of the minimal realization (rank decisions of the
        controllability/observability staircase and the clean-up of
        round-off coefficients).

    Returns
    -------
    control.TransferFunction
        SISO, named ``G_<channel>``, input and output labelled.

    Raises
    ------
    ValueError
        Unknown ``channel``, a bad operating point, or a model whose inputs
        are not ``U1..U4``.

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.linearization import channel_tf
    >>> G = channel_tf(qc.QuadrotorModel(), "roll")
    >>> [round(float(c), 4) for c in G.num[0][0]], [float(c) for c in G.den[0][0]]
    ([30.6667], [1.0, 0.0, 0.0])
    >>> channel_tf(qc.QuadrotorModel(), "x").den[0][0].size - 1   # x / U3 ~ 1 / s^4
    4
    """
    model = _check_model(model)
    ch = _tf_channel(channel)
    if model.actuation != "wrench":
        raise ValueError(f"channel_tf needs a wrench-level model (inputs U1..U4); this model has "
                         f"actuation={model.actuation!r}")
    tol = _real(tol, "tol", minimum=0.0, maximum=1.0, strict=True)
    out, inp = ch.state, ch.input
    sys = linearize(model, x_op, u_op, params)
    i, j = model.state_names.index(out), model.input_names.index(inp)
    A, B, C = sys.A, sys.B[:, [j]], sys.C[[i], :]
    Am, Bm, Cm = _minimal(A, B, C, tol)
    import control

    if Am.shape[0] == 0:
        num, den = np.array([0.0]), np.array([1.0])
    else:
        num, den = _siso_tf_coefficients(Am, Bm, Cm, 0.0, tol)
    nz = np.flatnonzero(num)
    num = num[nz[0]:] if nz.size else np.array([0.0])
    G = control.tf(num, den)
    G = control.minreal(G, tol=math.sqrt(tol), verbose=False)
    return control.tf(G.num[0][0], G.den[0][0], inputs=[inp], outputs=[out], name=f"G_{ch.name}")
