"""Analytic step responses and a duck-typed simulation result, shared by the
tests of quadctl.stepresponse and quadctl.tables; an airframe in RotorPy's terms,
shared by the RotorPy oracle tests."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["DEG", "first_order", "second_order", "FakeResult", "fake_run", "rotorpy_params"]

DEG = math.pi / 180.0


def first_order(t, tau):
    return 1.0 - np.exp(-t / tau)


def second_order(t, zeta, wn):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2)."""
    if abs(zeta - 1.0) < 1e-6:
        return 1.0 - (1.0 + wn * t) * np.exp(-wn * t)
    if zeta < 1.0:
        wd = wn * math.sqrt(1.0 - zeta**2)
        return 1.0 - np.exp(-zeta * wn * t) * (
            np.cos(wd * t) + zeta / math.sqrt(1.0 - zeta**2) * np.sin(wd * t)
        )
    r = math.sqrt(zeta**2 - 1.0)
    p1, p2 = -wn * (zeta - r), -wn * (zeta + r)
    return 1.0 + (p2 * np.exp(p1 * t) - p1 * np.exp(p2 * t)) / (p1 - p2)


class FakeResult:
    """Duck-typed stand-in for quadctl.simulation.SimulationResult."""

    def __init__(self, t, series, refs, diverged=False, t_diverged=None, label="run"):
        self.t = np.asarray(t)
        self._series, self._refs = series, refs
        self.channels = tuple(series)
        self.diverged, self.t_diverged, self.label = diverged, t_diverged, label

    def __getitem__(self, name):
        return self._series[name]

    def reference(self, name):
        return self._refs[name]


def fake_run(tau=0.3, zeta=None, diverged=False, t_diverged=None, label="run", t_end=10.0):
    """A tilt-scenario-like run: the angles fall from 15 deg to 0 and the altitude climbs
    from 3 to 4 m, each with a first-order (``zeta=None``) or second-order shape."""
    t = np.linspace(0.0, t_end, 5001)
    shape = first_order(t, tau) if zeta is None else second_order(t, zeta, 1.0 / tau)
    a = 15.0 * DEG
    series = {"phi": a * (1 - shape), "theta": a * (1 - shape), "psi": a * (1 - shape),
              "z": 3.0 + shape}
    refs = {"phi": np.zeros_like(t), "theta": np.zeros_like(t), "psi": np.zeros_like(t),
            "z": np.full_like(t, 4.0)}
    return FakeResult(t, series, refs, diverged, t_diverged, label)


def rotorpy_params(af):
    """An :class:`~quadctl.airframes.Airframe` in RotorPy's terms (its
    ``rotor_directions`` are the directions of the drag torques, minus our spins)."""
    p, lay = af.params, af.layout
    return {
        "mass": p.mass, "Ixx": p.Ixx, "Iyy": p.Iyy, "Izz": p.Izz,
        "Ixy": p.Ixy, "Ixz": p.Ixz, "Iyz": p.Iyz, "num_rotors": 4,
        "rotor_pos": {f"r{j + 1}": p.arm_length * np.array([*lay.positions[j], 0.0])
                      for j in range(4)},
        "rotor_directions": -np.array(lay.spins), "rI": np.zeros(3),
        "c_Dx": p.cd_x, "c_Dy": p.cd_y, "c_Dz": p.cd_z, "k_eta": p.Kf, "k_m": p.Km,
        "k_d": p.k_d, "k_z": p.k_z, "k_h": p.k_h, "k_flap": 0.0, "tau_m": p.tau_m,
        "rotor_speed_min": p.omega_min, "rotor_speed_max": p.omega_max,
        "motor_noise_std": 0.0,
    }
