"""Stored references for the default test tier, computed without quadctl.

The default tier compares quadctl against these files; the full tier
(``-m slow``) recomputes the same quantities live and checks that each file is
still what the live computation gives.  Every reference here is an
*independent* computation: a right-hand side written again in numpy from the
thesis's equations (in quadctl's conventions, ``docs/conventions.rst``) and
integrated by scipy, never a number quadctl returned.

Regenerate (after a change of an equation, a default parameter or scipy)::

    python tests/data/make_references.py

``rk4_solve_ivp.npz``
    The 15 deg tilt scenario (phi = theta = psi = 15 deg, z from 3 m to 4 m) for
    5 s under the four PID loops of eqs 4.7-4.10 with gentle gains (no rotor
    saturates), at the wrench, rotor-speed and voltage actuation levels, by
    ``solve_ivp`` (DOP853, rtol 1e-10, atol 1e-12), sampled every 0.25 s:
    the plant state and the four PID integrators.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

HERE = Path(__file__).resolve().parent

# Table 3.1 and the motor law eq 3.24 (quadctl.QuadrotorParams' defaults, typed in
# again; the tests check that they are still quadctl's defaults)
PARAMS = dict(mass=0.650, Ixx=7.5e-3, Iyy=7.5e-3, Izz=1.3e-2, arm_length=0.23, Jr=6e-5,
              Kf=3.13e-5, Km=7.5e-7, g=9.81, Rmot=0.6, Kmot=5.2e-3, Ks=0.0, Kr_motor=7.5e-7,
              omega_min=0.0, omega_max=math.inf)
GAIN_NAMES = tuple(f"{c}_{t}" for c in ("roll", "pitch", "yaw", "altitude")
                   for t in ("kp", "ki", "kd"))
# gains within the airframe's authority at 15 degrees (no rotor saturates)
GENTLE = dict(roll_kp=1.5, roll_ki=0.2, roll_kd=0.4, pitch_kp=1.5, pitch_ki=0.2, pitch_kd=0.4,
              yaw_kp=0.05, yaw_ki=0.005, yaw_kd=0.03, altitude_kp=3.0, altitude_ki=0.5,
              altitude_kd=2.0)
ACTUATIONS = ("wrench", "rotor_speed", "voltage")
TILT_DEG, Z0, Z_REF = 15.0, 3.0, 4.0
T_FINAL, SAMPLE = 5.0, 0.25
IVP = dict(method="DOP853", rtol=1e-10, atol=1e-12)


def mixer(P):
    """``U = M Omega^2`` (eq 3.27, quadctl's "+" rotor numbering)."""
    Kf, Km = P["Kf"], P["Km"]
    return np.array([[Kf, Kf, Kf, Kf], [0, -Kf, 0, Kf], [Kf, 0, -Kf, 0], [Km, -Km, Km, -Km]])


def motor(P):
    """``(r0, r1, r2, r3)`` of eq 3.24, ``Omega' = -r0 - r1 Omega - r2 Omega^2 + r3 v``."""
    J = P["Jr"]
    return (P["Ks"] / J, P["Kmot"] ** 2 / (P["Rmot"] * J), P["Kr_motor"] / J,
            P["Kmot"] / (P["Rmot"] * J))


def hover_speed(P):
    return math.sqrt(P["mass"] * P["g"] / (4 * P["Kf"]))


def pid_rhs(actuation, gains=GENTLE, P=PARAMS):
    """``f(t, z)`` of the closed loop: plant (12 states, + 4 rotor speeds at the voltage
    level) and the four PID integrators ``int e_phi, int e_theta, int e_psi, int e_z``.

    PID with ``e = r - y`` and the derivative on the error (``-y'`` for these constant
    references), its output the wrench ``U1..U4``, the altitude loop with tilt gravity
    compensation ``U1 = (m g + PID_z) / max(cos phi cos theta, 0.2)``; the wrench goes
    through the clipped inverse mixer (squared speeds >= 0); at the voltage level an
    ideal speed controller applies the steady-state voltage of eq 3.24 for those
    speeds and the rotor speeds follow eq 3.24.  Rotation: eq 3.32 (Euler rates as body
    rates) with the gyroscopic term; translation ``r'' = (U1/m) R e3 - g e3``.
    """
    k = [float(gains[n]) for n in GAIN_NAMES]
    m, g, l = P["mass"], P["g"], P["arm_length"]
    Ixx, Iyy, Izz, Jr = P["Ixx"], P["Iyy"], P["Izz"], P["Jr"]
    M = mixer(P)
    Minv = np.linalg.inv(M)
    r0, r1, r2, r3 = motor(P)
    lo, hi = P["omega_min"], P["omega_max"]
    ref = (0.0, 0.0, 0.0, Z_REF)
    nx = 16 if actuation == "voltage" else 12

    def f(t, z):
        phi, dphi, th, dth, psi, dpsi, zz, dz = z[:8]
        ints = z[nx:nx + 4]
        e = (ref[0] - phi, ref[1] - th, ref[2] - psi, ref[3] - zz)
        rates = (dphi, dth, dpsi, dz)
        v = [k[3 * i] * e[i] + k[3 * i + 1] * ints[i] - k[3 * i + 2] * rates[i]
             for i in range(4)]
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
        cp, sp = math.cos(psi), math.sin(psi)
        U_cmd = np.array([(v[3] + m * g) / max(cf * ct, 0.2), v[0], v[1], v[2]])
        w_cmd = np.sqrt(np.clip(Minv @ U_cmd, lo ** 2, hi ** 2))
        if actuation == "voltage":
            volts = (r0 + r1 * w_cmd + r2 * w_cmd ** 2) / r3
            v_lo = (r0 + r1 * lo + r2 * lo ** 2) / r3
            v_hi = (r0 + r1 * hi + r2 * hi ** 2) / r3 if math.isfinite(hi) else math.inf
            volts = np.clip(volts, v_lo, v_hi)
            W = z[12:16]
            omega = np.maximum(W, 0.0)
            dW = -r0 - r1 * W - r2 * W ** 2 + r3 * volts
        else:
            omega = np.clip(w_cmd, lo, hi)
            dW = np.zeros(0)
        U1, U2, U3, U4 = M @ omega ** 2
        Or = -omega[0] + omega[1] - omega[2] + omega[3]
        T = U1 / m
        return np.concatenate([[
            dphi, (l * U2 + (Iyy - Izz) * dth * dpsi - Jr * dth * Or) / Ixx,
            dth, (l * U3 + (Izz - Ixx) * dphi * dpsi + Jr * dphi * Or) / Iyy,
            dpsi, (U4 + (Ixx - Iyy) * dphi * dth) / Izz,
            dz, T * cf * ct - g,
            z[9], T * (cf * st * cp + sf * sp),
            z[11], T * (cf * st * sp - sf * cp)], dW, e])

    return f, nx


def tilt_start(actuation, P=PARAMS):
    """The tilt scenario's initial state: angles 15 deg, z = 3 m, at rest, rotors (voltage
    level) at the hover speed, integrators zero."""
    f, nx = pid_rhs(actuation, P=P)
    z0 = np.zeros(nx + 4)
    z0[[0, 2, 4]] = math.radians(TILT_DEG)
    z0[6] = Z0
    if nx == 16:
        z0[12:16] = hover_speed(P)
    return z0


def rk4_solve_ivp(actuation):
    """``(t, x, xc)`` of the tilt scenario by solve_ivp, sampled every ``SAMPLE`` s."""
    f, nx = pid_rhs(actuation)
    t = np.arange(int(round(T_FINAL / SAMPLE)) + 1) * SAMPLE
    sol = solve_ivp(f, (0.0, T_FINAL), tilt_start(actuation), t_eval=t, **IVP)
    if not sol.success:
        raise RuntimeError(f"{actuation}: solve_ivp failed: {sol.message}")
    return t, sol.y[:nx].T, sol.y[nx:].T


def references():
    """Every array of ``rk4_solve_ivp.npz``, by name."""
    out = {"gain_names": np.array(GAIN_NAMES), "gains": np.array([GENTLE[n] for n in GAIN_NAMES]),
           "param_names": np.array(list(PARAMS)), "params": np.array(list(PARAMS.values()))}
    for act in ACTUATIONS:
        t, x, xc = rk4_solve_ivp(act)
        out["t"] = t
        out[f"{act}_x"], out[f"{act}_xc"] = x, xc
    return out


def main():
    path = HERE / "rk4_solve_ivp.npz"
    np.savez_compressed(path, **references())
    print(f"wrote {path.relative_to(HERE.parents[1])}")


if __name__ == "__main__":
    main()
