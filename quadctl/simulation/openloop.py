"""Open-loop runs from sampled input histories, as python-control's
``input_output_response(sys, T, U, X0)`` and MATLAB's ``lsim(sys, u, t, x0)``.

:func:`input_response` drives a :class:`~quadctl.model.QuadrotorModel` with an
array of inputs at any actuation level (wrench, rotor speeds, voltages) and,
optionally, an array of exogenous inputs (force, torque, wind).  Between two
samples the input is interpolated linearly (python-control's convention;
``interpolation="zoh"`` holds each sample, as a digital controller's hold).
Each interval is integrated by fixed RK4 steps no longer than ``max_step``;
the result is a :class:`~quadctl.simulation.SimulationResult` sampled at
``T`` (the applied wrench, the rotor speeds and the saturation flags
included), so stepinfo, plots and tables read it as any other run.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .._validate import choice, positive
from ..model import DISTURBANCE_NAMES, QuadrotorModel
from ..params import QuadrotorParams
from .results import SimulationResult

__all__ = ["input_response"]

_STEPS: dict = {}


def _step_function(model: QuadrotorModel) -> ca.Function:
    """One RK4 step with the input linear between ``ua`` (start) and ``ub`` (end)."""
    key = model.structure_key()
    f = _STEPS.get(key)
    if f is None:
        x = ca.SX.sym("x", model.n_integrated)
        ua, ub = ca.SX.sym("ua", 4), ca.SX.sym("ub", 4)
        da, db = ca.SX.sym("da", model.nd), ca.SX.sym("db", model.nd)
        h, p = ca.SX.sym("h"), ca.SX.sym("p", model.np)
        um, dm = 0.5 * (ua + ub), 0.5 * (da + db)
        f = model.f_integrated
        k1 = f(x, ua, p, da)
        k2 = f(x + 0.5 * h * k1, um, p, dm)
        k3 = f(x + 0.5 * h * k2, um, p, dm)
        k4 = f(x + h * k3, ub, p, db)
        xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        f = _STEPS[key] = ca.Function("qc_open_step", [x, ua, ub, da, db, h, p], [xn])
    return f


def _as_array(value, n, width, name, names):
    a = np.asarray(value, dtype=float)
    if a.ndim == 1 and width == 1:
        a = a[:, None]
    if a.ndim == 1 and a.size == width:
        a = np.tile(a, (n, 1))
    if a.ndim == 2 and a.shape == (width, n) and a.shape != (n, width):
        a = a.T                                   # python-control's (inputs, time) layout
    if a.shape != (n, width):
        raise ValueError(f"{name} must have shape ({n}, {width}) (one row per time in T, "
                         f"columns {', '.join(names)}) or ({width}, {n}), got "
                         f"{np.shape(value)}")
    if not np.all(np.isfinite(a)):
        i, j = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"{name} must be finite; {name}[{i}, {j}] ({names[j]}) is {a[i, j]!r}")
    return a


def input_response(model: QuadrotorModel, T, U, x0=None, *, params=None, d=None,
                   interpolation: str = "linear", max_step: float = 1e-3,
                   label: str = "") -> SimulationResult:
    """Simulate the model open loop from a sampled input history.

    Parameters
    ----------
    model : QuadrotorModel
        The plant; ``U`` is in its actuation units (:attr:`~quadctl.model.
        QuadrotorModel.input_names`: ``U1..U4``, ``Omega1..4`` or ``v1..4``).
    T : array_like, shape (n,)
        Sample times [s], increasing (not necessarily evenly spaced).
    U : array_like, shape (n, 4) or (4, n)
        The input at each time (a shape ``(4,)`` input is held constant).
    x0 : array_like or mapping, optional
        Initial state (default hover at the origin; at the rotor-speed
        states, the hover speeds).
    params : QuadrotorParams, optional
        Plant parameters (default the model's).
    d : array_like, shape (n, 9) or (9,), optional
        Exogenous inputs ``fx, fy, fz`` [N], ``tx, ty, tz`` [N m], ``wx, wy, wz``
        [m/s] at each time (default zero).
    interpolation : {"linear", "zoh"}
        Between samples: linear (python-control's ``input_output_response``)
        or held from the earlier sample (a zero-order hold).
    max_step : float
        Longest RK4 step [s]; each interval is split into equal steps.
    label : str
        Name of the run in tables and plots.

    Returns
    -------
    SimulationResult
        Sampled at ``T``; ``u`` is the input, ``wrench``, ``omega`` and
        ``saturated`` what the actuators made of it, ``xc`` empty,
        ``references`` zero, ``controller`` ``"open loop"``.  A run whose
        state stops being finite ends there (``diverged``, ``t_diverged``).

    Raises
    ------
    ValueError, TypeError
        Wrong shapes, non-finite entries, decreasing times or an unknown
        interpolation, before any work.

    Examples
    --------
    >>> import numpy as np, quadctl as qc
    >>> m = qc.QuadrotorModel(actuation="rotor_speed")
    >>> T = np.linspace(0.0, 1.0, 101)
    >>> U = np.full((101, 4), m.params.hover_speed * 1.01)     # 2 % more thrust
    >>> r = qc.input_response(m, T, U, x0=m.hover_state(z=1.0))
    >>> round(float(r["z"][-1] - 1.0), 4)                      # 0.5 (0.0201 g) t^2
    0.0986
    """
    if not isinstance(model, QuadrotorModel):
        raise TypeError(f"model must be a QuadrotorModel, got {type(model).__name__}")
    interpolation = choice(interpolation, "interpolation", ("linear", "zoh"))
    max_step = positive(max_step, "max_step")
    t = np.asarray(T, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
        raise ValueError(f"T must be a 1-D array of at least 2 finite times, got shape "
                         f"{np.shape(T)}")
    if not np.all(np.diff(t) > 0):
        i = int(np.argmax(~(np.diff(t) > 0)))
        raise ValueError(f"T must increase; T[{i + 1}] = {t[i + 1]!r} <= T[{i}] = {t[i]!r}")
    n = t.size
    u = _as_array(U, n, 4, "U", model.input_names)
    dv = (np.zeros((n, model.nd)) if d is None
          else _as_array(d, n, model.nd, "d", DISTURBANCE_NAMES))
    if params is None:
        params = model.params
    if not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    pv = params.to_vector()
    if x0 is None:
        xs = model.hover_state(params=params)
    else:
        from .._validate import named_vector

        xs = named_vector(x0, model.hover_state(params=params), model.state_names, "x0")
    step = _step_function(model)
    # every RK4 step: its interval, the fraction of the interval at its ends
    hs = np.diff(t)
    nsub = np.maximum(1, np.ceil(hs / max_step - 1e-9).astype(int))
    k = np.repeat(np.arange(n - 1), nsub)
    frac = np.concatenate([np.arange(m) / m for m in nsub])
    h = np.repeat(hs / nsub, nsub)
    if interpolation == "linear":
        a0, a1 = frac, frac + 1.0 / np.repeat(nsub, nsub)
        ua = u[k] + (u[k + 1] - u[k]) * a0[:, None]
        ub = u[k] + (u[k + 1] - u[k]) * a1[:, None]
        da = dv[k] + (dv[k + 1] - dv[k]) * a0[:, None]
        db = dv[k] + (dv[k + 1] - dv[k]) * a1[:, None]
    else:
        ua = ub = u[k]
        da = db = dv[k]
    N = k.size
    roll = step.mapaccum(N)
    s0 = model.to_integrated(xs)
    X = np.asarray(roll(s0, ua.T, ub.T, da.T, db.T, h[None, :], pv)).T   # (N, n_integrated)
    ends = np.cumsum(nsub) - 1
    Ss = np.vstack([s0[None, :], X[ends]])
    good = np.all(np.isfinite(Ss), axis=1) & np.all(np.abs(Ss) < 1e10, axis=1)
    last = n if good.all() else int(np.argmin(good))
    diverged = last < n
    Ss, ts, us, ds = Ss[:last], t[:last], u[:last], dv[:last]
    Xs = model.to_published(Ss)
    if last and model.attitude != "euler":
        Xs[0] = xs  # the initial state as given, not its round trip through the quaternion
    act = model.actuator.map(max(last, 1))
    if last:
        Ua, Om, Sa = (np.asarray(v).T for v in act(Xs.T, us.T, pv))
    else:
        Ua = Om = Sa = np.zeros((0, 4))
    return SimulationResult(
        t=ts, x=Xs, xc=np.zeros((last, 0)), u=us, wrench=Ua, omega=Om,
        saturated=Sa.astype(bool), references=np.zeros((last, 6)), disturbance=ds,
        cost=math.inf if diverged else 0.0, diverged=diverged,
        t_diverged=float(t[last]) if diverged else None,
        state_names=tuple(model.state_names), controller_state_names=(),
        input_names=tuple(model.input_names), params=params, label=label,
        scenario="input history", controller="open loop", cost_name="none",
        design_params=None, backend="vm",
        quaternion=Ss[:, 0:4].copy() if model.attitude != "euler" else None)
