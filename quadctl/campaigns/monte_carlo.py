"""Monte-Carlo campaigns: how a control law holds up under uncertainty.

:func:`montecarlo` draws plant parameters (mass, inertias, arm, ``Kf``,
``Km``, ``Jr``, drag, motor constants...), initial states, disturbance
pulses and gains from :class:`Uniform` and :class:`Normal` specs, runs
every sample through the compiled closed loop, and returns a
:class:`MonteCarloResult`: per-sample cost, divergence (with its time),
step-response characteristics per channel (MATLAB ``stepinfo`` semantics,
computed inside the compiled loop, see :mod:`quadctl.campaigns`), peak
rotor speed and saturated fraction; the success rate with a Wilson
confidence interval, percentiles, a summary :class:`~quadctl.Table`,
histograms and response envelopes.

The controller always believes in the model's nominal parameters (as in
:func:`~quadctl.simulate`): the samples are the *plant's*.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..channels import ATTITUDE_ALTITUDE
from ..channels import channel as _channel
from ..channels import state_names as _state_names
from ..model import STATE_NAMES, QuadrotorModel
from ..params import PARAM_NAMES, QuadrotorParams
from ..scenarios import Scenario
from ..simulation import closed_loop
from ..simulation._args import (as_scenario, check_model_controller, gain_matrix,
                                warn_idle_options)
from ..tables import Table
from . import _engine
from .workers import chunks, local_threads, run_tasks

__all__ = ["Uniform", "Normal", "montecarlo", "MonteCarloResult", "wilson_interval",
           "METRICS"]

METRICS = _engine.METRICS
"""The step-response characteristics a campaign can measure per channel
(:func:`~quadctl.stepinfo`'s, without ``TransientTime``)."""

_DIST_FIELDS = ("magnitude", "start", "duration")
_TILT = {_channel("roll").state, _channel("pitch").state}  # bounded by 90 deg


# ---------------------------------------------------------------------------
# sampling specs
# ---------------------------------------------------------------------------

def _real(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


class _Spec:
    """What :class:`Uniform` and :class:`Normal` share: the `relative` flag and `draw`."""

    def _settle(self, **values):
        """Check `relative`, then store the checked float `values`."""
        if not isinstance(self.relative, bool):
            raise TypeError(f"{type(self).__name__}.relative must be a bool, got {self.relative!r}")
        for name, v in values.items():
            object.__setattr__(self, name, v)

    def draw(self, rng: np.random.Generator, n: int, nominal: float) -> np.ndarray:
        """``n`` values (``rng.uniform`` for :class:`Uniform`, ``rng.normal``
        for :class:`Normal`), scaled to `nominal` if relative.

        Parameters
        ----------
        rng : numpy.random.Generator
        n : int
            Number of values.
        nominal : float
            The quantity's nominal value (used if `relative`).

        Returns
        -------
        numpy.ndarray
            Shape ``(n,)``.
        """
        u = self._sample(rng, n)
        return nominal * (1.0 + u) if self.relative else u


@dataclass(frozen=True)
class Uniform(_Spec):
    """A uniformly distributed quantity on ``[low, high)``.

    Parameters
    ----------
    low, high : float
        Bounds, in the quantity's unit, or fractions of its nominal value
        if `relative` (``Uniform(-0.1, 0.1, relative=True)``: nominal
        +- 10 %).
    relative : bool
        ``value = nominal * (1 + draw)`` instead of ``value = draw``.

    Examples
    --------
    >>> import numpy as np
    >>> Uniform(0.55, 0.65).draw(np.random.default_rng(0), 3, nominal=0.65).round(3)
    array([0.614, 0.577, 0.554])
    >>> Uniform(-0.1, 0.1, relative=True).draw(np.random.default_rng(0), 1, 2.0).round(3)
    array([2.055])
    """

    low: float
    high: float
    relative: bool = False

    def __post_init__(self):
        lo, hi = _real("Uniform.low", self.low), _real("Uniform.high", self.high)
        if not hi > lo:
            raise ValueError(f"Uniform.high must exceed Uniform.low, got low={lo!r}, high={hi!r}")
        self._settle(low=lo, high=hi)

    def _sample(self, rng, n):
        return rng.uniform(self.low, self.high, n)


@dataclass(frozen=True)
class Normal(_Spec):
    """A normally distributed quantity.

    Parameters
    ----------
    mean, std : float
        Mean and standard deviation, in the quantity's unit, or fractions
        of its nominal value if `relative` (``Normal(0, 0.05,
        relative=True)``: nominal with a 5 % standard deviation).
    relative : bool
        ``value = nominal * (1 + draw)`` instead of ``value = draw``.

    Examples
    --------
    >>> import numpy as np
    >>> Normal(0.0, 0.1, relative=True).draw(np.random.default_rng(1), 2, 0.65).round(4)
    array([0.6725, 0.7034])
    """

    mean: float = 0.0
    std: float = 1.0
    relative: bool = False

    def __post_init__(self):
        m, s = _real("Normal.mean", self.mean), _real("Normal.std", self.std)
        if not s >= 0:
            raise ValueError(f"Normal.std must be non-negative, got {s!r}")
        self._settle(mean=m, std=s)

    def _sample(self, rng, n):
        return rng.normal(self.mean, self.std, n)


def _draw(spec, rng, n, nominal, name) -> np.ndarray:
    """Values of one sampled quantity: a spec, a number (fixed) or ``n`` given values."""
    if isinstance(spec, (Uniform, Normal)):
        return spec.draw(rng, n, nominal)
    if isinstance(spec, (int, float, np.integer, np.floating)) and not isinstance(spec, bool):
        return np.full(n, _real(name, spec))
    try:
        a = np.asarray(spec, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a Uniform, a Normal, a number or {n} values, got "
                        f"{type(spec).__name__}") from None
    if a.shape != (n,):
        raise ValueError(f"{name}: {n} given values expected, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: the given values must be finite")
    return a.copy()


INERTIA = "inertia"
"""The ``params`` key that draws the inertia tensor as one (see :func:`montecarlo`)."""

_INERTIA_FIELDS = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")


def _inertia_draws(spec, rng, n, base) -> dict:
    """Inertia tensors of ``n`` rigid bodies whose mass spreads along each body axis by a
    drawn factor.

    The inertia is ``J = tr(S) I - S`` with ``S = int r r^T dm`` the second moment of the
    mass, positive semi-definite for any body (which is the triangle inequality of ``J``'s
    principal moments).  Each sample scales ``S`` by ``D S D`` with ``D = diag(sqrt(f_x),
    sqrt(f_y), sqrt(f_z))``: a congruence, so every sample is a rigid body.  The factors
    are three independent draws of ``spec`` (x, then y, then z), relative specs about 1.
    """
    f = np.stack([_draw(spec, rng, n, 1.0, f"params[{INERTIA!r}]") for _ in range(3)],
                 axis=1)
    if not np.all(f > 0):
        b = int(np.argmin(f.min(axis=1)))
        raise ValueError(f"params[{INERTIA!r}]: the factors that scale the mass's second "
                         f"moments must be > 0; sample {b} draws {f[b].tolist()}")
    J = base.inertia
    S = 0.5 * np.trace(J) * np.eye(3) - J
    d = np.sqrt(f)
    Sb = S[None, :, :] * d[:, :, None] * d[:, None, :]
    Jb = np.trace(Sb, axis1=1, axis2=2)[:, None, None] * np.eye(3) - Sb
    out = dict(zip(("Ixx", "Iyy", "Izz"), np.diagonal(Jb, axis1=1, axis2=2).T))
    for name, (i, j) in (("Ixy", (0, 1)), ("Ixz", (0, 2)), ("Iyz", (1, 2))):
        if J[i, j] != 0.0:
            out[name] = Jb[:, i, j]
    return out


def _mapping(value, name):
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{name} must be a mapping name -> spec, got {type(value).__name__}")
    for k in value:
        if not isinstance(k, str):
            raise TypeError(f"{name}: keys must be str, got {k!r}")
    return dict(value)


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple:
    """Wilson score interval of a success probability.

    Parameters
    ----------
    successes, n : int
        Successes out of ``n`` trials.
    level : float
        Confidence level in (0, 1).

    Returns
    -------
    tuple of float
        ``(low, high)``, within ``[0, 1]``; ``(0, 1)`` for ``n = 0``.

    Examples
    --------
    >>> [round(v, 4) for v in wilson_interval(50, 100)]
    [0.4038, 0.5962]
    >>> wilson_interval(10, 10)[1]
    1.0
    """
    from statistics import NormalDist  # the normal quantile (scipy.stats is slow to import)

    if not 0.0 < float(level) < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if n == 0:
        return (0.0, 1.0)
    z = NormalDist().inv_cdf(0.5 + level / 2.0)
    p = successes / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    lo = 0.0 if successes == 0 else max(0.0, mid - half)
    hi = 1.0 if successes == n else min(1.0, mid + half)
    return (lo, hi)


# ---------------------------------------------------------------------------
# the result
# ---------------------------------------------------------------------------

@dataclass(frozen=True, repr=False, eq=False)
class MonteCarloResult:
    """Per-sample outcomes of a Monte-Carlo campaign, with their statistics.

    Returned by :func:`montecarlo`.

    Attributes
    ----------
    n : int
        Number of samples.
    samples : dict
        Name -> drawn values, shape ``(n,)``: plant parameters by name
        (``"mass"`` [kg], ``"Ixx"`` [kg m^2], ...), initial states as
        ``"x0.<state>"`` (rad, m, ...), disturbance fields as
        ``"<channel>.<field>"`` of the scenario's pulses (``"fz.start"``
        [s]; ``"#i"`` appended when several pulses share a channel) and
        gains as ``"gain.<name>"``.
    cost : numpy.ndarray
        Integrated cost per sample (``inf`` where the run diverged).
    diverged : numpy.ndarray of bool
    t_diverged : numpy.ndarray
        Divergence time [s] (NaN where the run did not diverge).
    success : numpy.ndarray of bool
        Not diverged and every channel ended within its tolerance of its
        reference (see :func:`montecarlo`).
    metrics : dict
        Channel (state name) -> characteristic -> values ``(n,)``
        (:func:`~quadctl.stepinfo`'s names and units: s, %, rad or m; NaN
        where undefined or diverged).
    peak_rotor_speed : numpy.ndarray
        Largest rotor speed over the run and the rotors [rad/s] (NaN when
        the campaign was run with ``rotor=False``).
    saturated_fraction : numpy.ndarray
        Fraction of the samples in which a rotor was saturated (NaN with
        ``rotor=False``).
    failures : dict
        Why runs failed, per channel (state name): ``(count, median final
        error, median tolerance)`` of the runs that did not diverge but
        ended outside that channel's tolerance (rad or m); the summary and
        the repr name them.
    sign_changes : numpy.ndarray
        ``(n, 4)`` sign changes per second of ``U1..U4``'s deviation from hover
        (:func:`~quadctl.control_activity`'s count, made in the loop; NaN with
        ``rotor=False``).
    final_state : numpy.ndarray
        ``(n, nx)`` plant states at the end (NaN for the states the loop
        did not need to integrate, e.g. ``x, y`` of attitude control, when
        ``rotor=False``).
    tolerance : dict
        Channel -> absolute tolerance used for `success` (a default one is
        ``None``: see :func:`montecarlo`).
    channels : tuple of str
    label, controller, scenario : str
    """

    n: int
    samples: dict
    cost: np.ndarray
    diverged: np.ndarray
    t_diverged: np.ndarray
    success: np.ndarray
    metrics: dict
    peak_rotor_speed: np.ndarray
    saturated_fraction: np.ndarray
    final_state: np.ndarray
    tolerance: dict
    channels: tuple
    label: str = ""
    controller: str = ""
    scenario: str = ""
    sign_changes: np.ndarray | None = None
    failures: dict | None = None

    # -- statistics ---------------------------------------------------------
    @property
    def success_rate(self) -> float:
        """Fraction of successful samples."""
        return float(np.mean(self.success)) if self.n else math.nan

    def confidence_interval(self, level: float = 0.95) -> tuple:
        """Wilson score interval of the success rate (see :func:`wilson_interval`).

        Parameters
        ----------
        level : float
            Confidence level in (0, 1).

        Returns
        -------
        tuple of float
            ``(low, high)``.
        """
        return wilson_interval(int(np.sum(self.success)), self.n, level)

    def metric(self, name: str, channel=None) -> np.ndarray:
        """Values of a per-sample quantity.

        Parameters
        ----------
        name : str
            ``"cost"``, ``"t_diverged"``, ``"peak_rotor_speed"``,
            ``"saturated_fraction"``, or a characteristic of
            :data:`METRICS` (then `channel` is needed).
        channel : str, optional
            A channel name, state or alias (``"roll"``, ``"phi"``).

        Returns
        -------
        numpy.ndarray
            Shape ``(n,)``.
        """
        if channel is None:
            if name in ("cost", "t_diverged", "peak_rotor_speed", "saturated_fraction"):
                return getattr(self, name)
            raise ValueError(f"metric {name!r} needs a channel (one of {self.channels}), or "
                             f"use 'cost', 't_diverged', 'peak_rotor_speed', "
                             f"'saturated_fraction'")
        c = _channel(channel).state
        if c not in self.metrics:
            raise ValueError(f"channel {channel!r} was not measured; channels are "
                             f"{self.channels}")
        if name not in self.metrics[c]:
            raise ValueError(f"metric {name!r} was not measured; metrics are "
                             f"{tuple(self.metrics[c])}")
        return self.metrics[c][name]

    def percentiles(self, name: str, channel=None, q=(5, 50, 95)) -> np.ndarray:
        """Percentiles of a quantity over the samples where it is finite.

        Parameters
        ----------
        name, channel
            As :meth:`metric`.
        q : sequence of float
            Percentiles in [0, 100].

        Returns
        -------
        numpy.ndarray
            One value per ``q`` (NaN if no sample has a finite value).
        """
        v = self.metric(name, channel)
        v = v[np.isfinite(v)]
        q = np.asarray(q, dtype=float)
        if v.size == 0:
            return np.full(q.shape, np.nan)
        return np.percentile(v, q)

    def summary(self, q=(5, 50, 95), level: float = 0.95) -> Table:
        """The campaign as a :class:`~quadctl.Table`: one row per quantity.

        Columns: the quantity, its unit, the number of samples where it
        is finite, the mean and the percentiles ``q``; the title gives the
        success rate and its Wilson interval.

        Parameters
        ----------
        q : sequence of float
            Percentiles in [0, 100].
        level : float
            Confidence level of the success rate's interval.

        Returns
        -------
        Table
        """
        lo, hi = self.confidence_interval(level)
        rows = []

        def add(label, unit, v, scale=1.0):
            f = v[np.isfinite(v)] * scale
            pct = np.percentile(f, q) if f.size else [math.nan] * len(q)
            rows.append([label, unit, int(f.size), float(f.mean()) if f.size else math.nan,
                         *[float(x) for x in pct]])

        add("cost", "", self.cost)
        for c in self.channels:
            ch = _channel(c)
            for m, v in self.metrics[c].items():
                if m in ("Overshoot", "Undershoot"):
                    unit, scale = "%", 1.0
                elif m.endswith("Time"):
                    unit, scale = "s", 1.0
                else:
                    unit, scale = ch.display_unit, ch.scale
                add(f"{ch.name} {m}", unit, v, scale)
        if np.any(np.isfinite(self.peak_rotor_speed)):
            add("peak rotor speed", "rad/s", self.peak_rotor_speed)
            add("saturated samples", "%", self.saturated_fraction, 100.0)
            if self.sign_changes is not None:
                add("sign changes (most of U1..U4)", "1/s", self.sign_changes.max(axis=1))
        title = (f"Monte Carlo{': ' + self.label if self.label else ''} ({self.n} samples): "
                 f"success {100 * self.success_rate:.1f} % "
                 f"[{100 * lo:.1f}, {100 * hi:.1f}] ({100 * level:g} % Wilson)")
        return Table(["quantity", "unit", "finite", "mean", *[f"p{x:g}" for x in q]], rows,
                     title=title, caption=f"{self.controller} on {self.scenario!r}; "
                     f"{int(np.sum(self.diverged))} of {self.n} runs diverged"
                     f"{self._why().replace(', off the band', '; ended off the band')}.")

    def to_pandas(self):
        """One row per sample: the drawn values, the outcomes and the characteristics.

        Returns
        -------
        pandas.DataFrame
        """
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("MonteCarloResult.to_pandas needs pandas (pip install pandas)") \
                from None
        d = dict(self.samples)
        d.update(cost=self.cost, diverged=self.diverged, t_diverged=self.t_diverged,
                 success=self.success, peak_rotor_speed=self.peak_rotor_speed,
                 saturated_fraction=self.saturated_fraction)
        for c, ms in self.metrics.items():
            for m, v in ms.items():
                d[f"{c}.{m}"] = v
        return pd.DataFrame(d)

    def scenarios(self, n=None) -> list:
        """The samples as scenarios: plant parameters, initial state and pulses of each.

        ``qc.simulate(model, controller, mc.scenarios()[b])`` re-runs sample
        ``b``; ``qc.tune(controller, space, scenarios=mc.scenarios(20))``
        tunes the gains for the expected cost over the first 20 samples.

        Parameters
        ----------
        n : int, optional
            The first ``n`` samples (default all).

        Returns
        -------
        list of Scenario
        """
        ctx = getattr(self, "_context", None)
        if not ctx:
            raise ValueError("this result has no campaign context")
        m = self.n if n is None else int(n)
        if not 0 < m <= self.n:
            raise ValueError(f"n must be in [1, {self.n}], got {n!r}")
        out = []
        for b in range(m):
            sc = ctx["scenarios"](b)
            out.append(sc.replace(x0=tuple(ctx["X0"][b][:len(STATE_NAMES)]), params=ctx["params"](b),
                                  name=f"{sc.name}, sample {b}"))
        return out

    # -- figures ------------------------------------------------------------
    def hist(self, name: str = "cost", channel=None, ax=None, bins: int = 30):
        """Histogram of a quantity over the samples where it is finite.

        Parameters
        ----------
        name, channel
            As :meth:`metric`.
        ax : matplotlib.axes.Axes, optional
        bins : int

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        v = self.metric(name, channel)
        f = v[np.isfinite(v)]
        if ax is None:
            fig, ax = plt.subplots(figsize=(5, 3.2))
        else:
            fig = ax.figure
        ax.hist(f, bins=bins, color="C0", alpha=0.8)
        what = name if channel is None else f"{_channel(channel).name} {name}"
        ax.set_xlabel(what)
        ax.set_ylabel("samples")
        ax.set_title(f"{self.label or self.controller}: {what} ({f.size} of {self.n} finite)")
        fig.tight_layout()
        return fig

    def envelope(self, n: int = 50, channels=None, q=(5, 95), axes=None):
        """Response envelopes: the first ``n`` samples simulated with trajectories.

        Per channel, the median response and the band between the
        percentiles ``q`` over the samples that did not diverge, with the
        reference.

        Parameters
        ----------
        n : int
            Number of samples re-simulated (the first ``n``).
        channels : sequence of str, optional
            Default: the campaign's.
        q : pair of float
        axes : sequence of matplotlib Axes, optional

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        from ..simulation import simulate_batch

        ctx = getattr(self, "_context", None)
        if not ctx:
            raise ValueError("this result has no campaign context to re-simulate")
        m = min(int(n), self.n)
        chans = _state_names(channels) if channels is not None else self.channels
        runs = []
        for b in range(m):
            runs.extend(simulate_batch(ctx["model"], ctx["controller"], ctx["scenarios"](b),
                                       gains=ctx["K"][b], params=[ctx["params"](b)],
                                       x0=ctx["X0"][b][None, :], cost=ctx["cost"],
                                       backend=ctx["backend"], workers=1))
        ok = [r for r in runs if not r.diverged]
        if axes is None:
            fig, axes = plt.subplots(len(chans), 1, figsize=(6, 1.9 * len(chans)), sharex=True,
                                     squeeze=False)
            axes = axes[:, 0]
        else:
            fig = axes[0].figure
        for ax, c in zip(axes, chans):
            ch = _channel(c)
            if ok:
                Y = np.stack([r[c] for r in ok]) * ch.scale
                t = ok[0].t
                ax.fill_between(t, *np.percentile(Y, q, axis=0), color="C0", alpha=0.3,
                                label=f"p{q[0]:g}-p{q[1]:g}")
                ax.plot(t, np.median(Y, axis=0), color="C0", label="median")
                ax.plot(t, ok[0].reference(c) * ch.scale, "k:", lw=1, label="reference")
            ax.set_ylabel(f"{ch.name} [{ch.display_unit}]")
        axes[0].set_title(f"{self.label or self.controller}: {len(ok)} of {m} runs "
                          f"(diverged ones left out)")
        axes[0].legend(loc="upper right", fontsize="small")
        axes[-1].set_xlabel("t [s]")
        fig.tight_layout()
        return fig

    def __repr__(self):
        lo, hi = self.confidence_interval()
        return (f"<MonteCarloResult {self.label or self.controller} on {self.scenario!r}: "
                f"{self.n} samples, success {100 * self.success_rate:.1f} % "
                f"[{100 * lo:.1f}, {100 * hi:.1f}], {int(np.sum(self.diverged))} diverged"
                f"{self._why()}>")

    def _why(self) -> str:
        """``", off the band: z 43 (median error 0.37 m, band 0.02 m)"`` or ``""``."""
        if not self.failures:
            return ""
        parts = []
        for c, (k, e, t) in self.failures.items():
            if k:
                ch = _channel(c)
                parts.append(f"{ch.state} {k} (median error {e * ch.scale:.3g} "
                             f"{ch.display_unit}, band {t * ch.scale:.3g} {ch.display_unit})")
        return (", off the band: " + ", ".join(parts)) if parts else ""


# ---------------------------------------------------------------------------
# the campaign
# ---------------------------------------------------------------------------

def _as_rng(rng):
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, bool)) \
            or isinstance(rng, np.random.SeedSequence):
        return np.random.default_rng(rng)
    raise TypeError(f"rng must be a numpy Generator, a seed or None, got {type(rng).__name__}")


def _disturbance_slots(scenario: Scenario, cl) -> list:
    """``(name, field, position in s)`` of every disturbance field of the scenario
    (positions from the closed loop's :attr:`~quadctl.simulation.ClosedLoop.scenario_layout`)."""
    lay = cl.scenario_layout
    counts = {}
    for d in scenario.disturbances:
        counts[d.channel] = counts.get(d.channel, 0) + 1
    seen, slots = {}, []
    for k, d in enumerate(scenario.disturbances):
        i = seen[d.channel] = seen.get(d.channel, -1) + 1
        tag = d.channel if counts[d.channel] == 1 else f"{d.channel}#{i}"
        block = lay.indices(f"dist{k}")
        for j, f in enumerate(_DIST_FIELDS):
            slots.append((tag, f, int(block[j])))
    return slots


def _inputs(model, controller, scenario, cl, cost, n, rng, params, x0, disturbances, gains):
    """Draw every sample (in a fixed order) and build the loop's numbers."""
    samples = {}
    base = (scenario.params or model.params)
    pspec = _mapping(params, "params")
    for k in pspec:
        if k not in PARAM_NAMES and k != INERTIA:
            raise ValueError(f"params: unknown parameter {k!r}; parameters are {PARAM_NAMES} "
                             f"(or {INERTIA!r}, the inertia tensor drawn as one)")
    both = sorted(set(pspec) & set(_INERTIA_FIELDS)) if INERTIA in pspec else []
    if both:
        raise ValueError(f"params: {INERTIA!r} draws the whole inertia tensor; it cannot be "
                         f"given with {both}")
    P = np.tile(base.to_vector(), (n, 1))
    for k, spec in pspec.items():
        if k == INERTIA:
            for name, v in _inertia_draws(spec, rng, n, base).items():
                P[:, PARAM_NAMES.index(name)] = v
                samples[name] = v
            continue
        v = _draw(spec, rng, n, getattr(base, k), f"params[{k!r}]")
        P[:, PARAM_NAMES.index(k)] = v
        samples[k] = v
    if len(pspec) > 0:  # each sample an airframe (QuadrotorParams' checks, across fields too)
        for b in range(n):
            try:
                QuadrotorParams.from_vector(P[b])
            except ValueError as exc:
                drawn = ", ".join(f"{k}={P[b, PARAM_NAMES.index(k)]:.6g}" for k in pspec)
                raise ValueError(f"params: sample {b} ({drawn}) is not an airframe: {exc}") \
                    from None
    xspec = _mapping(x0, "x0")
    x_nom = scenario.initial_state()
    X0 = np.tile(x_nom, (n, 1))
    for k, spec in xspec.items():
        if k in model.state_names:
            name = k
        else:
            try:
                name = _channel(k).state
            except ValueError:
                raise ValueError(f"x0: unknown state {k!r}; states are {model.state_names} "
                                 f"(or channel names)") from None
        j = model.state_names.index(name)
        v = _draw(spec, rng, n, x_nom[j], f"x0[{k!r}]")
        if name in _TILT and np.any(np.abs(v) >= math.pi / 2):
            raise ValueError(f"x0[{k!r}]: |{name}| must stay below 90 deg (the Euler-angle "
                             f"model is singular there); the spec draws {np.abs(v).max():.4g} rad")
        X0[:, j] = v
        samples[f"x0.{name}"] = v
    S = np.tile(cl.scenario_vector(scenario, cl.cost), (n, 1))
    dspec = _mapping(disturbances, "disturbances")
    slots = _disturbance_slots(scenario, cl)
    known = {f for _, f, _ in slots} | {f"{t}.{f}" for t, f, _ in slots}
    for k in dspec:
        if k not in known:
            raise ValueError(f"disturbances: {k!r} names no field of the scenario's pulses; "
                             f"names are {sorted(known) or '(the scenario has no pulses)'}")
    for k, spec in dspec.items():
        for tag, f, off in slots:
            if k in (f, f"{tag}.{f}"):
                v = _draw(spec, rng, n, S[0, off], f"disturbances[{k!r}]")
                if f == "duration" and np.any(v <= 0):
                    raise ValueError(f"disturbances[{k!r}]: durations must be positive")
                S[:, off] = v
                samples[f"{tag}.{f}"] = v
    gspec = _mapping(gains, "gains") if isinstance(gains, Mapping) else None
    if gspec is not None and any(isinstance(v, (Uniform, Normal)) or np.ndim(v) == 1
                                 for v in gspec.values()):
        names = controller.gains_type.names()
        K = np.tile(controller.gains.to_vector(), (n, 1))
        for k, spec in gspec.items():
            if k not in names:
                raise TypeError(f"gains: unknown gain {k!r}; gains are {names}")
            v = _draw(spec, rng, n, getattr(controller.gains, k), f"gains[{k!r}]")
            K[:, names.index(k)] = v
            samples[f"gain.{k}"] = v
    else:
        Kg = gain_matrix(controller, gains)
        if len(Kg) != 1:
            raise ValueError("gains: one gain set (or a mapping gain -> spec) expected")
        K = np.tile(Kg[0], (n, 1))
    if model.nx == 16 and X0.shape[1] == 12:
        hover = np.array([QuadrotorParams.from_vector(p).hover_speed for p in P])
        X0 = np.hstack([X0, np.repeat(hover[:, None], 4, axis=1)])
    return samples, K, P, X0, S


def _tolerances(channels, tolerance, st, y0, yf):
    """Absolute tolerance per channel and sample: given, or max(st |change|, 0.01)."""
    given = {}
    if tolerance is not None:
        if isinstance(tolerance, Mapping):
            for k, v in tolerance.items():
                given[_channel(k).state] = _real(f"tolerance[{k!r}]", v)
        else:
            t = _real("tolerance", tolerance)
            given = {c: t for c in channels}
    for c, v in given.items():
        if c not in channels:
            raise ValueError(f"tolerance: channel {c!r} is not measured ({channels})")
        if not v > 0:
            raise ValueError(f"tolerance[{c!r}] must be positive, got {v!r}")
    cols = []
    for i, c in enumerate(channels):
        cols.append(np.full(len(y0), given[c]) if c in given
                    else np.maximum(st * np.abs(yf[:, i] - y0[:, i]), 0.01))
    return np.stack(cols, axis=1) if cols else np.zeros((len(y0), 0)), \
        {c: given.get(c) for c in channels}


def montecarlo(model: QuadrotorModel, controller, scenario=None, n: int = 1000, *,
               params=None, x0=None, disturbances=None, gains=None, rng=None, workers=None,
               channels=None, metrics=None, rotor: bool = True, tolerance=None, cost=None,
               settling_threshold: float = 0.02, rise_limits=(0.1, 0.9),
               chunk_size: int = 256, backend: str = "auto",
               label: str = "") -> MonteCarloResult:
    """Run a control law over ``n`` random samples of plant, initial state and disturbances.

    Every sample is drawn up front from ``rng`` (parameters, then initial
    states, then disturbance fields, then gains, each in the order given),
    so the same seed gives the same campaign bit for bit, on any
    ``workers``.

    Parameters
    ----------
    model : QuadrotorModel
        The plant's structure and the controller's nominal parameters.
    controller : Controller
    scenario : Scenario, optional
        Default: the thesis's 15-degree scenario.  A discrete law
        (:class:`~quadctl.NMPC`) needs a :class:`~quadctl.DigitalLoop` at its
        rate (``scenario.replace(control=nmpc.digital_loop())``), as in
        :func:`~quadctl.simulate`; without one the ValueError says so.
    n : int
        Number of samples.
    params : mapping, optional
        Plant parameter name (:data:`~quadctl.params.PARAM_NAMES`) ->
        :class:`Uniform`, :class:`Normal`, a number or ``n`` values;
        relative specs scale the scenario's (else the model's) value.
        Every sample must be an airframe (:class:`~quadctl.QuadrotorParams`'
        checks, across fields too: a sample whose inertias violate the
        triangle inequality is refused, naming it, before any run).  Drawn
        one by one, ``Ixx``, ``Iyy`` and ``Izz`` of +-10 % can do that (the
        thesis's 7.5e-3, 7.5e-3, 1.3e-2 leave 13 % of slack); the key
        ``"inertia"`` draws the tensor as one instead: the mass's second
        moment ``S = int r r^T dm`` (``J = tr(S) I - S``) is scaled along
        body x, y and z by three independent draws of the spec (relative
        specs about 1), ``S -> D S D`` with ``D = diag(sqrt f)``, so every
        sample is a rigid body; the drawn ``Ixx, Iyy, Izz`` (and non-zero
        products) are the samples' columns.
    x0 : mapping, optional
        State name or channel alias (``"phi"``, ``"roll"``, ``"dz"``) ->
        spec of the initial value (SI units, rad for angles); relative
        specs scale the scenario's initial value.
    disturbances : mapping, optional
        ``"magnitude"``, ``"start"`` or ``"duration"`` (every pulse of the
        scenario) or ``"<channel>.<field>"`` (``"fz.start"``) -> spec.
    gains : Gains or mapping, optional
        One gain set for every sample (Gains, or a dict of numbers that
        replaces the controller's), or a mapping gain name -> spec.
    rng : numpy.random.Generator or int, optional
        Random source (a seed gives a reproducible campaign).
    workers : int, callable, executor or Dask client, optional
        Where the samples run (:mod:`quadctl.campaigns.workers`); default
        every local core.
    channels : sequence of str, optional
        Channels measured (default roll, pitch, yaw, altitude).
    metrics : sequence of str, optional
        Characteristics measured per channel (names of :data:`METRICS`;
        default all).  Fewer metrics make the loop cheaper.
    rotor : bool
        Also measure the peak rotor speed and the saturated fraction (the
        loop then integrates every state and its outputs).
    tolerance : float or mapping, optional
        Absolute final-error tolerance per channel (rad, m) for
        ``success``.  Default: the settling band ``settling_threshold *
        |yfinal - yinit|``, at least 0.01 (rad or m).
    cost : Cost or str, optional
        Running cost (default: the scenario's
        :attr:`~quadctl.scenarios.Scenario.default_cost`, eq 5.1 for an
        attitude or altitude scenario).
    settling_threshold : float
        As :func:`~quadctl.stepinfo` (2 %).
    rise_limits : pair of float
        As :func:`~quadctl.stepinfo` (10 %, 90 %).
    chunk_size : int
        Samples per task.  The results do not depend on it.
    backend : {"auto", "c", "vm"}
    label : str

    Returns
    -------
    MonteCarloResult

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.campaigns import montecarlo, Uniform
    >>> mc = montecarlo(qc.QuadrotorModel(), qc.PID.preset("apso"),
    ...                 qc.Scenario.tilt(15, t_final=2.0), n=8,
    ...                 params={"mass": Uniform(0.55, 0.65)}, rng=1)
    >>> mc.n, mc.success_rate, mc.metrics["phi"]["SettlingTime"].shape
    (8, 1.0, (8,))
    """
    check_model_controller(model, controller)
    warn_idle_options(controller, model.params)
    scenario = as_scenario(scenario, None, None)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive int, got {n!r}")
    n = int(n)
    rng = _as_rng(rng)
    threads = local_threads(workers)
    chans = _state_names(ATTITUDE_ALTITUDE if channels is None else channels)
    mets = METRICS if metrics is None else tuple(metrics)
    for m in mets:
        if m not in METRICS:
            raise ValueError(f"metrics: unknown characteristic {m!r}; they are {METRICS}")
    if not isinstance(rotor, bool):
        raise TypeError(f"rotor must be a bool, got {rotor!r}")
    if not isinstance(label, str):
        raise TypeError(f"label must be a str, got {label!r}")
    from ..stepresponse import _check_options

    st, rt = _check_options(settling_threshold, rise_limits)
    cl = closed_loop(model, controller, scenario, cost, backend)
    samples, K, P, X0, S = _inputs(model, controller, scenario, cl, cost, n, rng, params, x0,
                                   disturbances, gains)
    job = _engine.Job.make(model, controller, scenario, cl.cost,
                           chans, mets, rotor, st, rt, backend)
    out = _run(job, K, P, X0, S, workers, threads, chunk_size)
    res = _engine.finish(out, job, cl.state_layout)
    tol, tol_given = _tolerances(chans, tolerance, st, out["y0"], out["yf"])
    err = np.abs(out["yf"] - res["final_state"][:, [_channel(c).index for c in chans]])
    success = ~res["diverged"] & np.all(err <= tol, axis=1)
    off = {c: ~res["diverged"] & (err[:, i] > tol[:, i]) for i, c in enumerate(chans)}
    breakdown = {c: (int(o.sum()), float(np.median(err[o, i])) if o.any() else 0.0,
                     float(np.median(tol[o, i])) if o.any() else 0.0)
                 for i, (c, o) in enumerate(off.items())}
    def params_of(b):
        return QuadrotorParams.from_vector(P[b])

    def scenario_of(b):
        if not scenario.disturbances:
            return scenario
        from ..scenarios import Disturbance

        lay = cl.scenario_layout
        ds = [Disturbance(d.channel, *(float(v) for v in S[b, lay[f"dist{i}"]]))
              for i, d in enumerate(scenario.disturbances)]
        return scenario.replace(disturbances=tuple(ds))

    ctx = {"model": model, "controller": controller, "scenario": scenario,
           "scenarios": scenario_of, "params": params_of, "K": K, "P": P, "X0": X0, "S": S,
           "cost": cost, "backend": backend, "channels": chans}
    result = MonteCarloResult(
        n=n, samples=samples, cost=res["cost"], diverged=res["diverged"],
        t_diverged=res["t_diverged"], success=success, metrics=res["metrics"],
        peak_rotor_speed=res["peak_rotor_speed"], saturated_fraction=res["saturated_fraction"],
        final_state=res["final_state"], tolerance=tol_given, channels=chans, label=label,
        controller=type(controller).__name__, scenario=scenario.name,
        sign_changes=res["sign_changes"], failures=breakdown)
    # what envelope() needs to re-simulate samples (not a field: not compared, not shown)
    object.__setattr__(result, "_context", ctx)
    return result


def _run(job, K, P, X0, S, workers, threads, chunk_size) -> dict:
    """Run the samples in chunks where ``workers`` says; concatenate in order."""
    parts = chunks(len(K), chunk_size)
    tasks = [(job, K[s], P[s], X0[s], S[s], threads or 1) for s in parts]
    outs = run_tasks(_engine.run_chunk, tasks, workers)
    return {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}
