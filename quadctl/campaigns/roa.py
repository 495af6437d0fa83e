"""Regions of attraction: from which initial tilts each law recovers.

:func:`region_of_attraction` sweeps a grid of initial roll and pitch
angles (optionally crossed with other initial states: yaw rate, altitude,
velocities) for several laws, runs every point through the campaign loop
of :func:`~quadctl.campaigns.monte_carlo` (no trajectories stored) and
returns a :class:`RegionOfAttraction`: per law and grid point whether the
run recovered (did not diverge and ended within its tolerance of the
references), diverged, its cost and saturated fraction; heat maps; and
the largest recoverable tilt per law in a :class:`~quadctl.Table`.

A law is given with its plant, so one call compares a law with ideal and
with rotor-limited actuators, or on the thesis's and the exact rigid-body
model: ``{"PID, limited": (QuadrotorModel(), PID(), QuadrotorParams(omega_max=319))}``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..channels import ATTITUDE_ALTITUDE
from ..channels import channel as _channel
from ..controllers.base import Controller
from ..model import QuadrotorModel
from ..params import QuadrotorParams
from ..scenarios import Scenario
from ..tables import Table
from .monte_carlo import montecarlo

__all__ = ["region_of_attraction", "RegionOfAttraction", "default_template"]

_ROLL, _PITCH = _channel("roll").state, _channel("pitch").state


def default_template(t_final: float = 10.0) -> Scenario:
    """The scenario a region is swept in: hover at 3 m commanded to 4 m, level attitude.

    The initial roll and pitch are replaced by the grid's; everything else
    (yaw 0, rates 0) is as here unless ``others`` sweeps it.

    Parameters
    ----------
    t_final : float
        Horizon [s].

    Returns
    -------
    Scenario

    Examples
    --------
    >>> s = default_template()
    >>> s.reference_values()["z"], s.t_final
    ((4.0,), 10.0)
    """
    z = _channel("altitude").state
    refs = {c: 0.0 for c in ATTITUDE_ALTITUDE}
    refs["altitude"] = 4.0
    return Scenario(x0={z: 3.0}, references=refs, t_final=t_final, name="region of attraction")


@dataclass(frozen=True, repr=False, eq=False)
class RegionOfAttraction:
    """Which grid points each law recovers from.

    Returned by :func:`region_of_attraction`.

    Attributes
    ----------
    labels : tuple of str
        The laws, in the order given.
    roll, pitch : numpy.ndarray
        The grid's initial roll and pitch angles [deg].
    others : dict
        State name -> swept values (SI units), crossed with the tilt grid.
    recovered : dict
        Label -> bool array, shape ``(len(pitch), len(roll), *others)``.
    diverged : dict
        Label -> bool array of the same shape.
    cost : dict
        Label -> integrated cost (``inf`` where diverged).
    saturated_fraction : dict
        Label -> fraction of samples with a saturated rotor.
    scenario : str
        Name of the template scenario.
    """

    labels: tuple
    roll: np.ndarray
    pitch: np.ndarray
    others: dict
    recovered: dict
    diverged: dict
    cost: dict
    saturated_fraction: dict
    scenario: str = ""

    def _tilt_ok(self, label):
        r = self.recovered[label]
        return r.reshape(r.shape[0], r.shape[1], -1).all(axis=2)

    def largest_tilt(self, label: str, *, diagonal: bool = False) -> float:
        """Largest recoverable tilt [deg] of a law.

        ``diagonal=False``: the largest grid angle ``a`` such that every
        point with ``|roll| <= a`` and ``|pitch| <= a`` (and every value of
        the other swept states) recovers.  ``diagonal=True``: the largest
        ``a`` such that every grid point with ``roll = pitch`` and
        ``|roll| <= a`` recovers (the thesis's tilt, roll and pitch
        together).  NaN when not even the smallest tilt recovers.

        Parameters
        ----------
        label : str
            The law.
        diagonal : bool
            Only the points with ``roll = pitch``.

        Returns
        -------
        float
        """
        if label not in self.recovered:
            raise KeyError(f"no law {label!r}; laws are {self.labels}")
        ok = self._tilt_ok(label)
        R, Pt = np.meshgrid(np.abs(self.roll), np.abs(self.pitch))
        if diagonal:
            mask = np.isclose(R, Pt) & np.isclose(np.meshgrid(self.roll, self.pitch)[0],
                                                  np.meshgrid(self.roll, self.pitch)[1])
            levels = np.unique(R[mask])
        else:
            mask = np.ones_like(ok)
            levels = np.unique(np.concatenate([np.abs(self.roll), np.abs(self.pitch)]))
        best = math.nan
        for a in levels:
            inside = mask & (R <= a + 1e-12) & (Pt <= a + 1e-12)
            if inside.any() and ok[inside].all():
                best = float(a)
            else:
                break
        return best

    def table(self) -> Table:
        """Largest recoverable tilt per law, and the share of the grid recovered.

        Returns
        -------
        Table
        """
        rows = []
        for lab in self.labels:
            r = self.recovered[lab]
            rows.append([lab, self.largest_tilt(lab), self.largest_tilt(lab, diagonal=True),
                         100.0 * float(r.mean()), 100.0 * float(self.diverged[lab].mean())])
        ext = ", ".join(f"{k} in {list(np.round(v, 4))}" for k, v in self.others.items())
        return Table(["law", "largest tilt, square (deg)", "largest tilt, roll = pitch (deg)",
                      "grid recovered (%)", "grid diverged (%)"], rows,
                     title="Region of attraction",
                     caption=f"Initial roll {self.roll.min():g}..{self.roll.max():g} deg and "
                             f"pitch {self.pitch.min():g}..{self.pitch.max():g} deg"
                             f"{', ' + ext if ext else ''} on {self.scenario!r}; 'square': "
                             f"every point with |roll|, |pitch| up to the angle recovers.",
                     fmt=[None, ".4g", ".4g", ".1f", ".1f"])

    def heatmap(self, labels=None, axes=None):
        """One panel per law: recovered (green), not settled (amber), diverged (red).

        A cell is green when every run on it (every value of the other swept
        initial states, :attr:`others`) recovers, red when one diverges,
        amber otherwise; the figure's legend says so.

        Parameters
        ----------
        labels : sequence of str, optional
            Default: every law.
        axes : sequence of matplotlib Axes, optional

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        labels = list(self.labels if labels is None else labels)
        if axes is None:
            cols = min(3, len(labels))
            rows = math.ceil(len(labels) / cols)
            fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.1 * rows),
                                     squeeze=False)
            for ax in axes.ravel()[len(labels):]:
                ax.set_visible(False)
            axes = axes.ravel()
        else:
            fig = axes[0].figure
        cmap = ListedColormap(["#d62728", "#ffbf00", "#2ca02c"])
        dr = (self.roll[1] - self.roll[0]) / 2 if len(self.roll) > 1 else 0.5
        dp = (self.pitch[1] - self.pitch[0]) / 2 if len(self.pitch) > 1 else 0.5
        ext = [self.roll[0] - dr, self.roll[-1] + dr, self.pitch[0] - dp, self.pitch[-1] + dp]
        for ax, lab in zip(axes, labels):
            rec = self.recovered[lab].reshape(len(self.pitch), len(self.roll), -1)
            div = self.diverged[lab].reshape(rec.shape)
            code = np.where(rec.all(axis=2), 2, np.where(div.any(axis=2), 0, 1))
            ax.imshow(code, origin="lower", extent=ext, cmap=cmap, vmin=0, vmax=2,
                      aspect="auto", interpolation="nearest")
            a = self.largest_tilt(lab)
            ax.set_title(f"{lab}\nlargest tilt {a:.0f}°" if np.isfinite(a) else lab,
                         fontsize="small")
            ax.set_xlabel("initial roll [deg]")
            ax.set_ylabel("initial pitch [deg]")
        from matplotlib.patches import Patch

        meaning = ("diverged", "not settled (none diverged)", "recovered")
        fig.legend(handles=[Patch(color=c, label=m) for c, m in zip(cmap.colors, meaning)][::-1],
                   loc="lower center", ncol=3, fontsize="small", frameon=False)
        fig.tight_layout(rect=(0, 0.08, 1, 1))
        return fig

    def __repr__(self):
        parts = ", ".join(f"{lab}: {self.largest_tilt(lab):.0f} deg" for lab in self.labels)
        return f"<RegionOfAttraction {len(self.pitch)}x{len(self.roll)} grid; {parts}>"


def _law(label, entry):
    if isinstance(entry, Controller):
        return QuadrotorModel(), entry, None
    if isinstance(entry, tuple) and len(entry) in (2, 3):
        model, ctrl = entry[0], entry[1]
        p = entry[2] if len(entry) == 3 else None
        if not isinstance(model, QuadrotorModel) or not isinstance(ctrl, Controller):
            raise TypeError(f"laws[{label!r}] must be (QuadrotorModel, Controller[, "
                            f"QuadrotorParams]), got {tuple(type(e).__name__ for e in entry)}")
        if p is not None and not isinstance(p, QuadrotorParams):
            raise TypeError(f"laws[{label!r}]: the plant parameters must be QuadrotorParams, "
                            f"got {type(p).__name__}")
        return model, ctrl, p
    raise TypeError(f"laws[{label!r}] must be a Controller or a tuple (model, controller[, "
                    f"plant params]), got {type(entry).__name__}")


def _angles(values, name):
    a = np.atleast_1d(np.asarray(values, dtype=float))
    if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a non-empty 1-D array of finite angles [deg]")
    if np.any(np.abs(a) >= 90):
        raise ValueError(f"{name}: angles must be strictly between -90 and 90 deg, got "
                         f"{a[np.abs(a) >= 90][0]!r}")
    if np.any(np.diff(a) <= 0):
        raise ValueError(f"{name} must be strictly increasing")
    return a


def region_of_attraction(laws, roll=None, pitch=None, *, others=None, scenario=None,
                         tolerance=None, rotor: bool = True, workers=None,
                         backend: str = "auto") -> RegionOfAttraction:
    """Sweep initial roll and pitch and report from where each law recovers.

    Parameters
    ----------
    laws : mapping
        Label -> a Controller (on the default :class:`QuadrotorModel`), or
        a tuple ``(model, controller)`` or ``(model, controller,
        plant_params)``: the plant parameters (e.g. rotor-speed limits
        ``omega_max``) of the runs; the controller keeps the model's.
    roll, pitch : array_like, optional
        Initial angles [deg], strictly increasing (default 0 to 85 in
        steps of 5; ``pitch`` defaults to ``roll``).
    others : mapping, optional
        State name or channel alias -> values (SI units), crossed with the
        tilt grid (``{"dpsi": [0, 2], "dz": [-1, 0, 1]}``).
    scenario : Scenario, optional
        The template (references, horizon, disturbances); default
        :func:`default_template`.  Its initial roll and pitch are replaced.
        A discrete law (:class:`~quadctl.NMPC`) flies in a
        :class:`~quadctl.DigitalLoop` at its rate: on the default template in
        its own (``controller.digital_loop()``, the other laws continuously);
        a given template must have one (``control=``), else a ValueError
        says how to add it.
    tolerance : float or mapping, optional
        As :func:`~quadctl.campaigns.monte_carlo`.
    rotor : bool
        Also measure the saturated fraction.
    workers, backend
        As :func:`~quadctl.campaigns.monte_carlo`.

    Returns
    -------
    RegionOfAttraction

    Examples
    --------
    >>> import quadctl as qc
    >>> from quadctl.campaigns import region_of_attraction, default_template
    >>> roa = region_of_attraction({"PID": qc.PID.preset("apso")}, roll=[0, 30], pitch=[0, 30],
    ...                            scenario=default_template(t_final=3.0))
    >>> roa.recovered["PID"].shape, roa.largest_tilt("PID")
    ((2, 2), 30.0)
    """
    if not isinstance(laws, Mapping) or not laws:
        raise TypeError("laws must be a non-empty mapping label -> law")
    entries = {}
    for k, v in laws.items():
        if str(k) in entries:
            first = next(j for j in laws if str(j) == str(k))
            raise ValueError(f"laws: the labels {first!r} and {k!r} are both {str(k)!r} in the "
                             f"results; give every law its own label")
        entries[str(k)] = _law(k, v)
    roll = _angles(np.arange(0.0, 86.0, 5.0) if roll is None else roll, "roll")
    pitch = roll.copy() if pitch is None else _angles(pitch, "pitch")
    template = default_template() if scenario is None else scenario
    if not isinstance(template, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(template).__name__}")
    extra = {}
    for k, v in (others or {}).items():
        name = k if k in QuadrotorModel().state_names else _channel(k).state
        vals = np.atleast_1d(np.asarray(v, dtype=float))
        if vals.ndim != 1 or vals.size == 0 or not np.all(np.isfinite(vals)):
            raise ValueError(f"others[{k!r}] must be a non-empty 1-D array of finite values")
        if name in (_ROLL, _PITCH):
            raise ValueError("others: roll and pitch are the grid itself (use roll=, pitch=)")
        extra[name] = vals
    grids = np.meshgrid(np.radians(pitch), np.radians(roll), *extra.values(), indexing="ij")
    shape = grids[0].shape
    x0 = {_PITCH: grids[0].ravel(), _ROLL: grids[1].ravel()}
    for (name, _), g in zip(extra.items(), grids[2:]):
        x0[name] = g.ravel()
    n = int(np.prod(shape))
    flown = {}
    for lab, (model, ctrl, p) in entries.items():
        sc = template if p is None else template.replace(params=p)
        if scenario is None and ctrl.discrete_law and sc.control is None:
            sc = sc.replace(control=ctrl.digital_loop())
        try:  # before any run: a law that cannot fly the template stops the sweep
            ctrl.check_scenario(sc)
        except ValueError as exc:
            raise ValueError(f"laws[{lab!r}]: {exc}") from None
        flown[lab] = sc
    rec, div, cost, sat = {}, {}, {}, {}
    for lab, (model, ctrl, p) in entries.items():
        sc = flown[lab]
        mc = montecarlo(model, ctrl, sc, n, x0=x0, rng=0, workers=workers, tolerance=tolerance,
                        metrics=(), rotor=rotor, backend=backend, label=lab)
        rec[lab] = mc.success.reshape(shape)
        div[lab] = mc.diverged.reshape(shape)
        cost[lab] = mc.cost.reshape(shape)
        sat[lab] = mc.saturated_fraction.reshape(shape)
    return RegionOfAttraction(labels=tuple(entries), roll=roll, pitch=pitch, others=extra,
                              recovered=rec, diverged=div, cost=cost, saturated_fraction=sat,
                              scenario=template.name)
