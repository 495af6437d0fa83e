"""Wind fields (``quadctl.world.wind``) against oracles from outside the code.

* the MIL-F-8785C / MIL-HDBK-1797 formulas, typed here from the standard
  (spectra, low-altitude intensities and scales, the 1-cosine gust), with a
  hand-worked low-altitude case;
* statistics: the realisation's variance over seeds and its Welch spectrum
  (``scipy.signal.welch``) against the spectra, with bounds derived from the
  sample's own standard error (Student t) plus, for Welch, a bound on the
  window's bias computed from the window and the formula;
* the conventions of the brief: axes, reference speed, structure versus
  numbers, seeds, SX expression equal to the numeric evaluation.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from scipy import integrate, signal, stats

from quadctl.world import ConstantWind, DrydenWind, GustWind, SumWind, WindField
from quadctl.world import wind as wind_module
from quadctl.world.wind import low_altitude_turbulence

FT = 0.3048            # m, international foot (exact)
KNOT = 1852.0 / 3600.0  # m/s, international knot (exact)


# -----------------------------------------------------------------------------
# the standard's formulas, written out here (MIL-F-8785C section 3.7)
# -----------------------------------------------------------------------------
def phi_u(Omega, sigma, L):
    """MIL-F-8785C longitudinal spectrum [(m/s)^2 / (rad/m)], one-sided in Omega [rad/m]."""
    return sigma ** 2 * (2 * L / math.pi) / (1 + (L * Omega) ** 2)


def phi_v(Omega, sigma, L):
    """MIL-F-8785C lateral/vertical spectrum [(m/s)^2 / (rad/m)]."""
    return sigma ** 2 * (L / math.pi) * (1 + 3 * (L * Omega) ** 2) / (1 + (L * Omega) ** 2) ** 2


def temporal(phi, omega, sigma, L, V):
    """Taylor's hypothesis: S(omega) = Phi(omega / V) / V [(m/s)^2 / (rad/s)]."""
    return phi(np.asarray(omega) / V, sigma, L) / V


def tail_u(x):
    """int_{x}^{inf} of the normalised u spectrum in x = L Omega: 1 - (2/pi) atan x."""
    return 1 - 2 / math.pi * math.atan(x)


def tail_v(x):
    """Same for v, w: the antiderivative of (1 + 3x^2)/(1 + x^2)^2 is 2 atan x - x/(1 + x^2)."""
    return 1 - (2 * math.atan(x) - x / (1 + x * x)) / math.pi


def sx_function(field):
    t = ca.SX.sym("t")
    q = ca.SX.sym("q", field.n_params)
    e = field.expression(t, q)
    assert isinstance(e, ca.SX) and e.shape == (3, 1)
    return ca.Function("wind", [t, q], [e])


def sx_eval(f, times, numbers):
    return np.array(f.map(len(times))(np.reshape(times, (1, -1)), numbers)).T


SPEC = dict(mean=(5.0, 0.0, 0.0), sigma=(1.0, 1.0, 0.5), scale=(50.0, 50.0, 10.0), f_max=2.0)
"""The turbulence of the statistical tests: V = 5 m/s from the mean, corners V/L of
0.1 and 0.5 rad/s, f_max = 2 Hz."""


# -----------------------------------------------------------------------------
# low-altitude model
# -----------------------------------------------------------------------------
def test_low_altitude_hand_worked_case():
    """h = 50 ft, W20 = 15 kn ("light" turbulence of MIL-F-8785C)."""
    k = 0.177 + 0.000823 * 50            # 0.21815
    L_u_ft = 50 / k ** 1.2               # by hand: 0.21815^1.2 = 0.160881 -> 310.79 ft
    assert L_u_ft == pytest.approx(310.79, abs=0.01)
    sigma_w_kn = 0.1 * 15                # 1.5 kn
    sigma_u_kn = sigma_w_kn / k ** 0.4   # by hand: 0.21815^0.4 = 0.543876 -> 2.7580 kn
    assert sigma_u_kn == pytest.approx(2.7580, abs=1e-4)

    sigma, scale = low_altitude_turbulence(50 * FT, 15 * KNOT)
    assert scale[2] == pytest.approx(50 * FT, rel=1e-14)                 # L_w = h = 15.24 m
    assert scale[0] == scale[1] == pytest.approx(L_u_ft * FT, rel=1e-13)
    assert sigma[2] == pytest.approx(1.5 * KNOT, rel=1e-14)              # 0.771667 m/s
    assert sigma[2] == pytest.approx(0.771667, abs=1e-6)
    assert sigma[0] == sigma[1] == pytest.approx(sigma_u_kn * KNOT, rel=1e-13)

    w = DrydenWind(altitude=50 * FT, wind_speed_20ft=15 * KNOT, rng=0)
    np.testing.assert_allclose(w.sigma_uvw, sigma, rtol=1e-15)
    np.testing.assert_allclose(w.scale_uvw, scale, rtol=1e-15)
    assert w.sigma is None and w.scale is None        # the fields stay as given
    assert "altitude=15.24 m" in repr(w)


def test_low_altitude_meets_the_isotropic_model_at_1000_ft():
    # at h = 1000 ft, 0.177 + 0.000823 h = 1: L_u = L_v = L_w = h and sigma_u = sigma_w
    sigma, scale = low_altitude_turbulence(1000 * FT, 20.0)
    np.testing.assert_allclose(scale, [1000 * FT] * 3, rtol=1e-12)
    np.testing.assert_allclose(sigma, [2.0] * 3, rtol=1e-12)


# -----------------------------------------------------------------------------
# spectra and the realisation's variance
# -----------------------------------------------------------------------------
@pytest.mark.parametrize("mean, airspeed, V", [((3.0, 4.0, 0.0), None, 5.0),
                                               ((0.0, 0.0, 0.0), None, 1.0),
                                               ((0.0, 0.0, 0.2), None, 1.0),
                                               ((3.0, 4.0, 0.0), 12.0, 12.0)])
def test_psd_is_the_mil_formula_through_taylors_hypothesis(mean, airspeed, V):
    sigma, L = (1.2, 0.8, 0.5), (40.0, 30.0, 8.0)
    w = DrydenWind(mean=mean, sigma=sigma, scale=L, airspeed=airspeed, rng=0)
    assert w.reference_speed == V            # the norm of the mean, at least 1 m/s
    om = np.geomspace(1e-4, 1e3, 50)
    want = np.column_stack([temporal(phi_u, om, sigma[0], L[0], V),
                            temporal(phi_v, om, sigma[1], L[1], V),
                            temporal(phi_v, om, sigma[2], L[2], V)])
    np.testing.assert_allclose(w.psd(om), want, rtol=1e-13)
    # each integrates to sigma^2 (one-sided)
    for i in range(3):
        total = integrate.quad(lambda o, i=i: w.psd(o)[i], 0, np.inf, limit=200)[0]
        assert total == pytest.approx(sigma[i] ** 2, rel=1e-7)


def test_exact_variance_is_sigma_squared_minus_the_truncated_tail():
    w = DrydenWind(**SPEC, rng=3)
    V, om_max = 5.0, 2 * math.pi * SPEC["f_max"]
    for i, (phi, tail) in enumerate([(phi_u, tail_u), (phi_v, tail_v), (phi_v, tail_v)]):
        s, L = SPEC["sigma"][i], SPEC["scale"][i]
        eps = tail(L * om_max / V)                          # analytic tail fraction
        quad = integrate.quad(lambda o, p=phi, s=s, L=L: temporal(p, o, s, L, V),
                              om_max, np.inf)[0]
        assert quad == pytest.approx(eps * s ** 2, rel=1e-8)  # the antiderivative checks out
        assert w.tail_fraction[i] == pytest.approx(eps, rel=1e-12)
        assert w.variance[i] == pytest.approx(s ** 2 * (1 - eps), rel=1e-12)
        assert 0 <= s ** 2 - w.variance[i] <= eps * s ** 2 * (1 + 1e-9)
    # the documented asymptotes 0.64/x_m (u) and 0.95/x_m (v, w)
    x_m = np.array(SPEC["scale"]) * om_max / V
    assert w.tail_fraction[0] == pytest.approx(2 / math.pi / x_m[0], rel=1e-3)
    assert w.tail_fraction[2] == pytest.approx(3 / math.pi / x_m[2], rel=3e-3)


def test_variance_over_seeds_is_sigma_squared():
    """E over phases of v(t)^2 is sigma^2 (1 - tail) at every t.  Per seed, the
    mean of v^2 over 1000 random times; the seeds are independent, so the mean
    over 24 seeds is within t_{1 - a/2, 23} standard errors (the seeds' own),
    a = 1e-4 per axis, of sigma^2 (1 - tail)."""
    spec = dict(SPEC, mean=(3.0, 4.0, 0.0))          # V = 5, u along (0.6, 0.8, 0)
    c, s = 0.6, 0.8
    times = np.random.default_rng(12345).uniform(0.0, 1e4, 1000)
    per_seed = []
    for seed in range(24):
        w = DrydenWind(**spec, rng=seed)
        d = w(times) - np.array(spec["mean"])
        u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        per_seed.append(np.mean(np.column_stack([u, v, d[:, 2]]) ** 2, axis=0))
    per_seed = np.array(per_seed)
    n = len(per_seed)
    mean, se = per_seed.mean(axis=0), per_seed.std(axis=0, ddof=1) / math.sqrt(n)
    t_crit = stats.t.ppf(1 - 1e-4 / 2, n - 1)
    om_max = 2 * math.pi * spec["f_max"]
    sigma2 = np.array(spec["sigma"]) ** 2
    eps = np.array([tail_u(spec["scale"][0] * om_max / 5), tail_v(spec["scale"][1] * om_max / 5),
                    tail_v(spec["scale"][2] * om_max / 5)])
    assert np.all(np.abs(mean - sigma2 * (1 - eps)) <= t_crit * se), (mean, sigma2, eps, se)
    # and against sigma^2 itself: the truncated tail on top of the sampling error
    assert np.all(np.abs(mean - sigma2) <= t_crit * se + eps * sigma2)


FS, NPERSEG, NSAMPLES, NSEEDS = 5.0, 1024, 2 ** 14, 16
BANDS = [(0.1, 0.2), (0.2, 0.4), (0.4, 0.8), (0.8, 1.6)]  # Hz, below f_max = 2 Hz


@pytest.fixture(scope="module")
def welch_runs():
    """Welch PSD [(m/s)^2/Hz] of 16 seeds, 2^14 samples at 5 Hz (above 2 f_max: no aliasing),
    Hann segments of 1024 (resolution 0.0049 Hz), 31 segments per record."""
    t = np.arange(NSAMPLES) / FS
    out = []
    for seed in range(NSEEDS):
        w = DrydenWind(**SPEC, rng=seed)
        f, p = signal.welch(w(t), fs=FS, nperseg=NPERSEG, axis=0)   # mean along x: u, v, w = x, y, z
        out.append(p)
    return f, np.array(out)


def _window_kernel():
    """The Hann window's spectral kernel K (density in 1/Hz, integral 1) on a fine grid."""
    win = signal.get_window("hann", NPERSEG)
    pad = 64
    W = np.abs(np.fft.fft(win, NPERSEG * pad)) ** 2
    df = FS / (NPERSEG * pad)
    return np.fft.fftfreq(NPERSEG * pad, 1 / FS), W / (W.sum() * df), df


def _bias_bound(S_hz, lo, hi):
    """Bound on |E[Welch] - S| averaged over a band.

    E[Welch](f) = int S(f') K(f - f') df' (random phases: the expected
    periodogram is the spectrum seen through the window's kernel K, symmetric,
    integral 1).  Split at |f' - f| = D resolution bins: inside, a second-order
    Taylor expansion (the first-order term cancels by symmetry) gives at most
    max|S''|/2 * int_{|d|<=D} d^2 K; outside, at most max S * int_{|d|>D} K.
    The smallest bound over D = 4, 6, 8 is used (each is valid).
    """
    d, K, df = _window_kernel()
    res = FS / NPERSEG
    best = np.inf
    for D in (4, 6, 8):
        near = np.abs(d) <= D * res
        m2, far = (d[near] ** 2 * K[near]).sum() * df, K[~near].sum() * df
        f = np.linspace(lo - D * res, hi + D * res, 4001)
        h = 1e-4
        S2 = np.abs(S_hz(f + h) - 2 * S_hz(f) + S_hz(f - h)) / h ** 2
        best = min(best, S2.max() / 2 * m2 + S_hz(np.array([0.0]))[0] * far)
    return best


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["u", "v", "w"])
def test_welch_spectrum_matches_the_mil_formula(welch_runs, axis):
    """Band averages of the Welch PSD over 16 seeds against the band average of
    2 pi S(2 pi f) (the formula per Hz).  The seeds are independent: the bound
    is t_{1 - a/2, 15} of their standard error, a = 1e-3 / 12 (Bonferroni over
    the 4 bands and 3 axes), plus the window's bias bound (_bias_bound, at most
    about 1 % here).  One seed's band average scatters by about 12 %: with 64
    cosines an octave holds 4 or 5 of them, and the two in the bins straddling
    the band's edges fall inside or outside at random; so the bound is about
    15-22 % of the value (the last assertion keeps it below 25 %)."""
    f, P = welch_runs
    V = 5.0
    phi = phi_u if axis == 0 else phi_v
    s, L = SPEC["sigma"][axis], SPEC["scale"][axis]

    def S_hz(fr):
        return 2 * math.pi * temporal(phi, 2 * math.pi * np.asarray(fr), s, L, V)

    t_crit = stats.t.ppf(1 - 1e-3 / 12 / 2, NSEEDS - 1)
    for lo, hi in BANDS:
        sel = (f >= lo) & (f < hi)
        est = P[:, sel, axis].mean(axis=1)                 # one band average per seed
        want = S_hz(f[sel]).mean()
        se = est.std(ddof=1) / math.sqrt(NSEEDS)
        tol = t_crit * se + _bias_bound(S_hz, lo, hi)
        assert abs(est.mean() - want) <= tol, (axis, lo, hi, est.mean(), want, se, tol)
        assert tol < 0.25 * want                            # the test has teeth
    # nothing above f_max (5 Hz sampling: no aliasing); only the window's leakage
    above = (f > 2.2) & (f <= 2.5)
    assert P[:, above, axis].mean() < 1e-3 * S_hz(2.0)


# -----------------------------------------------------------------------------
# axes
# -----------------------------------------------------------------------------
@pytest.mark.parametrize("mean, sigma, direction", [
    ((0.0, 3.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),    # u along the mean (y)
    ((3.0, 4.0, 1.0), (1.0, 0.0, 0.0), (0.6, 0.8, 0.0)),    # ... its horizontal part
    ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),    # no mean: x
    ((2.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)),    # v lateral, to the left of u
    ((0.0, 2.0, 0.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0)),
    ((3.0, 4.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),    # w up
])
def test_turbulence_axes(mean, sigma, direction):
    w = DrydenWind(mean=mean, sigma=sigma, scale=(20.0, 20.0, 20.0), rng=1)
    d = w(np.linspace(0, 50, 201)) - np.array(mean)
    assert np.abs(d).max() > 0.1
    e = np.array(direction)
    along = d @ e
    np.testing.assert_allclose(d, np.outer(along, e), atol=1e-14)


# -----------------------------------------------------------------------------
# the 1-cosine gust
# -----------------------------------------------------------------------------
def test_one_minus_cosine_gust():
    A = np.array([2.0, -1.0, 0.5])
    t0, Tr, Th = 1.5, 0.8, 2.0
    g = GustWind(tuple(A), start=t0, rise=Tr, hold=Th)
    np.testing.assert_array_equal(g(t0 - 1.0), 0.0)
    np.testing.assert_allclose(g(t0), 0.0, atol=1e-15)
    np.testing.assert_allclose(g(t0 + Tr / 2), A / 2, rtol=1e-14)
    np.testing.assert_allclose(g(t0 + Tr), A, rtol=1e-14)
    np.testing.assert_allclose(g(t0 + Tr + Th / 2), A, rtol=1e-14)          # hold
    np.testing.assert_allclose(g(t0 + Tr + Th + Tr / 2), A / 2, rtol=1e-14)  # fall
    np.testing.assert_allclose(g(t0 + 2 * Tr + Th), 0.0, atol=1e-15)
    np.testing.assert_allclose(g(t0 + 2 * Tr + Th + 5.0), 0.0, atol=1e-15)
    # the standard's shape in between: (A/2)(1 - cos(pi (t - t0)/Tr))
    for s in (0.1, 0.3, 0.7):
        np.testing.assert_allclose(g(t0 + s), A / 2 * (1 - math.cos(math.pi * s / Tr)), rtol=1e-13)
    # the fall mirrors the rise
    for s in (0.1, 0.3, 0.7):
        np.testing.assert_allclose(g(t0 + 2 * Tr + Th - s), g(t0 + s), rtol=1e-12)
    # zero slope at the start and the end of the rise (central differences):
    # |(g(t+h) - g(t-h)) / 2h| <= (pi/Tr)^2 |A| h / 4 there, vs the peak slope pi |A| / (2 Tr)
    h = 1e-6
    for tk in (t0, t0 + Tr, t0 + Tr + Th, t0 + 2 * Tr + Th):
        slope = (g(tk + h) - g(tk - h)) / (2 * h)
        assert np.all(np.abs(slope) <= (math.pi / Tr) ** 2 * np.abs(A) * h / 4 + 1e-9)
    mid = (g(t0 + Tr / 2 + h) - g(t0 + Tr / 2 - h)) / (2 * h)
    np.testing.assert_allclose(mid, math.pi * A / (2 * Tr), rtol=1e-6)


def test_gust_hold_inf_stays():
    g = GustWind((0.0, 0.0, -3.0), start=2.0, rise=1.0)
    assert g.hold == math.inf
    np.testing.assert_allclose(g([1.0, 3.0, 1e6]), [[0, 0, 0], [0, 0, -3.0], [0, 0, -3.0]],
                               atol=1e-15)
    f = sx_function(g)
    np.testing.assert_allclose(sx_eval(f, [1.0, 2.5, 3.0, 1e6], g.values()),
                               g([1.0, 2.5, 3.0, 1e6]), atol=1e-15)
    assert np.all(np.isfinite(sx_eval(f, np.linspace(0, 10, 11), g.values())))


# -----------------------------------------------------------------------------
# symbolic == numeric, structure, seeds
# -----------------------------------------------------------------------------
FIELDS = {
    "constant": ConstantWind((1.0, -2.0, 0.3)),
    "gust": GustWind((1.0, 2.0, -0.5), start=0.7, rise=0.4, hold=1.1),
    "dryden": DrydenWind(mean=(3.0, 4.0, 0.5), sigma=(1.0, 0.8, 0.4), scale=(40.0, 40.0, 8.0),
                         n_components=32, rng=11),
    "dryden-low": DrydenWind(altitude=10.0, wind_speed_20ft=8.0, n_components=5, rng=2),
    "sum": ConstantWind((2.0, 0.0, 0.0)) + GustWind((0.0, 1.0, 0.0), rise=0.5)
    + DrydenWind(sigma=(0.5, 0.5, 0.2), scale=(30.0, 30.0, 5.0), n_components=8, rng=5),
}


@pytest.mark.parametrize("name", sorted(FIELDS))
def test_symbolic_equals_numeric(name):
    field = FIELDS[name]
    times = np.concatenate([np.linspace(-1.0, 4.0, 51), [0.7, 1.1, 2.2, 2.6, 123.456, 1e4]])
    num = field(times)
    assert num.shape == (times.size, 3) and field(1.0).shape == (3,)
    np.testing.assert_array_equal(field(1.0), field(np.array([1.0]))[0])
    sym = sx_eval(sx_function(field), times, field.values())
    np.testing.assert_allclose(sym, num, rtol=1e-12, atol=1e-12)
    # numbers given as numpy, t as a float: a constant SX
    e = field.expression(1.1, field.values())
    np.testing.assert_allclose(np.array(ca.evalf(e)).ravel(), field(1.1), rtol=1e-12, atol=1e-12)
    assert len(field.values()) == field.n_params
    assert hash(field.structure_key()) is not None


def test_same_seed_bit_identical_other_seeds_differ():
    a, b = DrydenWind(**SPEC, rng=42), DrydenWind(**SPEC, rng=42)
    c = DrydenWind(**SPEC, rng=43)
    t = np.linspace(0, 100, 1001)
    assert a.values().tobytes() == b.values().tobytes()
    assert a(t).tobytes() == b(t).tobytes()
    assert a == b and hash(a) == hash(b) and a != c
    assert not np.allclose(a(t), c(t))
    # a Generator and a SeedSequence work the same way
    g1, g2 = np.random.default_rng(9), np.random.default_rng(9)
    x1, x2 = DrydenWind(**SPEC, rng=g1), DrydenWind(**SPEC, rng=g2)
    assert x1.values().tobytes() == x2.values().tobytes()
    assert DrydenWind(**SPEC, rng=g1) != x1                 # the generator moved on
    assert DrydenWind(**SPEC, rng=np.random.SeedSequence(9)) == DrydenWind(**SPEC, rng=9)
    # rng=None: a fresh seed, kept in the field, so the realisation can be rebuilt
    n1, n2 = DrydenWind(**SPEC), DrydenWind(**SPEC)
    assert n1 != n2 and isinstance(n1.rng, int)
    assert dataclasses.replace(n1) == n1 and str(n1.rng) in repr(n1)
    # numpy scalars are numbers; the draws do not depend on sigma, L, mean
    y = DrydenWind(mean=np.array([5, 0, 0]), sigma=np.array([1.0, 1.0, 0.5], dtype=np.float32),
                   scale=(np.float64(50), np.int64(50), 10), f_max=np.float32(2.0),
                   rng=np.int64(42))
    assert y == a


def test_other_numbers_same_expression():
    base = DrydenWind(**SPEC, n_components=16, rng=0)
    others = [DrydenWind(**SPEC, n_components=16, rng=1),
              DrydenWind(mean=(0.0, -2.0, 0.1), sigma=(2.0, 0.1, 0.3), scale=(5.0, 80.0, 2.0),
                         f_max=7.0, n_components=16, rng=2),
              DrydenWind(altitude=30.0, wind_speed_20ft=12.0, n_components=16, rng=3)]
    f = sx_function(base)                                   # built once
    t = np.linspace(0, 30, 61)
    for o in others:
        assert o.structure_key() == base.structure_key()
        np.testing.assert_allclose(sx_eval(f, t, o.values()), o(t), rtol=1e-12, atol=1e-12)
    assert DrydenWind(**SPEC, n_components=17, rng=0).structure_key() != base.structure_key()
    g1, g2 = GustWind((1, 0, 0), rise=2.0), GustWind((0, 3, 1), start=5.0, rise=0.1, hold=1.0)
    assert g1.structure_key() == g2.structure_key()
    fg = sx_function(g1)
    np.testing.assert_allclose(sx_eval(fg, t, g2.values()), g2(t), atol=1e-14)


def test_draws_lie_in_the_documented_bins():
    K = 12
    w = DrydenWind(**SPEC, n_components=K, rng=4)
    q = w.values()
    V, om_max = 5.0, 2 * math.pi * SPEC["f_max"]
    for i in range(3):
        base = 5 + 3 * K * i
        om, ph = q[base + K:base + 2 * K], q[base + 2 * K:base + 3 * K]
        corner = V / SPEC["scale"][i]
        e1 = min(0.01 * corner, 0.01 * om_max)
        edges = np.concatenate([[0.0], np.geomspace(e1, om_max, K)])
        assert np.all((om > edges[:-1] * (1 - 1e-12)) & (om <= edges[1:] * (1 + 1e-12)))
        assert np.all((ph >= 0) & (ph < 2 * math.pi))
        # the documented draws: one (2, 3, K) array of uniforms, jitter then phases; the
        # jitter is the position of omega_k inside its bin in the spectral distribution
        # F = 1 - tail (inverse-transform sampling, density ~ S), the phases 2 pi U
        u = np.random.default_rng(4).random((2, 3, K))
        np.testing.assert_allclose(ph, 2 * math.pi * u[1, i], rtol=1e-15)
        tail = tail_u if i == 0 else tail_v
        F = np.array([1 - tail(o * SPEC["scale"][i] / V) for o in om])
        F_edges = np.array([1 - tail(e * SPEC["scale"][i] / V) for e in edges])
        np.testing.assert_allclose((F - F_edges[:-1]) / np.diff(F_edges), u[0, i], atol=1e-9)
    np.testing.assert_array_equal(q[:5], [5.0, 0.0, 0.0, 1.0, 0.0])


def test_sums():
    a, b = ConstantWind((1.0, 0.0, 0.0)), GustWind((0.0, 2.0, 0.0), rise=1.0)
    d = DrydenWind(sigma=(1.0, 1.0, 1.0), scale=(10.0, 10.0, 10.0), n_components=4, rng=0)
    s = a + b + d
    assert isinstance(s, SumWind) and s.fields == (a, b, d)       # flattened
    assert sum([a, b, d]) == s
    t = np.linspace(0, 3, 7)
    np.testing.assert_allclose(s(t), a(t) + b(t) + d(t), rtol=1e-14)
    np.testing.assert_array_equal(s.values(), np.concatenate([a.values(), b.values(), d.values()]))
    assert s.structure_key() == ("SumWind", ("ConstantWind",), ("GustWind",), ("DrydenWind", 4))
    assert "SumWind(ConstantWind(velocity=(1.0, 0.0, 0.0)), GustWind(" in repr(s)


def test_reprs_are_readable():
    assert repr(ConstantWind((1, 2, 3))) == "ConstantWind(velocity=(1.0, 2.0, 3.0))"
    assert repr(GustWind((1, 0, 0), start=2, rise=0.5)) == (
        "GustWind(amplitude=(1.0, 0.0, 0.0), start=2.0, rise=0.5, hold=inf)")
    r = repr(DrydenWind(**SPEC, rng=3))
    for part in ("mean=(5, 0, 0) m/s", "sigma=(1, 1, 0.5) m/s", "scale=(50, 50, 10) m",
                 "V=5 m/s", "n_components=64", "f_max=2 Hz", "rng=3"):
        assert part in r, r


# -----------------------------------------------------------------------------
# validation
# -----------------------------------------------------------------------------
def _dryden(**kw):
    base = dict(sigma=(1.0, 1.0, 1.0), scale=(10.0, 10.0, 10.0), rng=0)
    base.update(kw)
    return DrydenWind(**base)


BAD = [
    (lambda: _dryden(sigma=(-1.0, 1.0, 1.0)), ValueError, r"DrydenWind\.sigma\[0\].*-1\.0"),
    (lambda: _dryden(sigma=(1.0, float("nan"), 1.0)), ValueError, r"DrydenWind\.sigma\[1\].*NaN"),
    (lambda: _dryden(sigma=(True, 1.0, 1.0)), TypeError, r"DrydenWind\.sigma\[0\].*bool"),
    (lambda: _dryden(sigma=(1.0, 1.0)), ValueError, r"DrydenWind\.sigma.*3 entries"),
    (lambda: _dryden(sigma=np.ones((2, 3))), ValueError, r"DrydenWind\.sigma.*shape \(2, 3\)"),
    (lambda: _dryden(scale=(10.0, 0.0, 10.0)), ValueError, r"DrydenWind\.scale\[1\].*0\.0"),
    (lambda: _dryden(scale=(10.0, 10.0, -3.0)), ValueError, r"DrydenWind\.scale\[2\].*-3\.0"),
    (lambda: _dryden(mean="abc"), TypeError, r"DrydenWind\.mean.*'abc'"),
    (lambda: _dryden(mean=(1.0, float("inf"), 0.0)), ValueError, r"DrydenWind\.mean\[1\].*inf"),
    (lambda: _dryden(n_components=0), ValueError, r"DrydenWind\.n_components.*0"),
    (lambda: _dryden(n_components=8.0), TypeError, r"DrydenWind\.n_components.*8\.0"),
    (lambda: _dryden(n_components=True), TypeError, r"DrydenWind\.n_components.*True"),
    (lambda: _dryden(f_max=0.0), ValueError, r"DrydenWind\.f_max.*0\.0"),
    (lambda: _dryden(f_max=float("inf")), ValueError, r"DrydenWind\.f_max.*inf"),
    (lambda: _dryden(airspeed=-2.0), ValueError, r"DrydenWind\.airspeed.*-2\.0"),
    (lambda: _dryden(rng=-1), ValueError, r"DrydenWind\.rng.*-1"),
    (lambda: _dryden(rng="seed"), TypeError, r"DrydenWind\.rng.*'seed'"),
    (lambda: _dryden(rng=True), TypeError, r"DrydenWind\.rng.*True"),
    (lambda: _dryden(altitude=10.0, wind_speed_20ft=5.0), ValueError, r"not both"),
    (lambda: DrydenWind(rng=0), ValueError, r"DrydenWind needs sigma and scale"),
    (lambda: DrydenWind(sigma=(1, 1, 1), rng=0), ValueError, r"DrydenWind\.scale is missing"),
    (lambda: DrydenWind(altitude=10.0, rng=0), ValueError, r"DrydenWind\.wind_speed_20ft is missing"),
    (lambda: DrydenWind(altitude=400.0, wind_speed_20ft=5.0), ValueError,
     r"DrydenWind\.altitude.*1000 ft.*400\.0"),
    (lambda: DrydenWind(altitude=0.0, wind_speed_20ft=5.0), ValueError, r"DrydenWind\.altitude.*0\.0"),
    (lambda: DrydenWind(altitude=10.0, wind_speed_20ft=-5.0), ValueError,
     r"DrydenWind\.wind_speed_20ft.*-5\.0"),
    (lambda: low_altitude_turbulence(False, 5.0), TypeError, r"altitude.*False"),
    (lambda: GustWind((1, 0, 0), rise=0.0), ValueError, r"GustWind\.rise.*0\.0"),
    (lambda: GustWind((1, 0, 0), rise=-1.0), ValueError, r"GustWind\.rise.*-1\.0"),
    (lambda: GustWind((1, 0, 0), rise=float("inf")), ValueError, r"GustWind\.rise.*inf"),
    (lambda: GustWind((1, 0, 0), hold=-1.0), ValueError, r"GustWind\.hold.*-1\.0"),
    (lambda: GustWind((1, 0, 0), start=float("nan")), ValueError, r"GustWind\.start.*NaN"),
    (lambda: GustWind((1, 0, 0, 0)), ValueError, r"GustWind\.amplitude.*3 entries"),
    (lambda: GustWind((1, 0, "x")), TypeError, r"GustWind\.amplitude\[2\].*'x'"),
    (lambda: ConstantWind((1.0, float("inf"), 0.0)), ValueError, r"ConstantWind\.velocity\[1\]"),
    (lambda: ConstantWind(3.0), TypeError, r"ConstantWind\.velocity.*3\.0"),
    (lambda: ConstantWind(None), TypeError, r"ConstantWind\.velocity.*None"),
    (lambda: SumWind(ConstantWind(), 1.0), TypeError, r"SumWind\.fields\[1\].*1\.0"),
    (lambda: SumWind(), ValueError, r"SumWind\.fields"),
    (lambda: ConstantWind()("now"), TypeError, r"\bt\b.*'now'"),
    (lambda: ConstantWind()(np.zeros((2, 2))), ValueError, r"\bt\b.*shape \(2, 2\)"),
    (lambda: ConstantWind()([0.0, float("nan")]), ValueError, r"\bt must be finite"),
    (lambda: ConstantWind().expression(ca.MX.sym("t"), [0, 0, 0]), TypeError, r"not MX"),
    (lambda: ConstantWind().expression(ca.SX.sym("t"), ca.SX.sym("q", 4)), ValueError,
     r"n_params = 3.*\(4, 1\)"),
    (lambda: ConstantWind().expression(ca.SX.sym("t", 2), [0, 0, 0]), ValueError, r"scalar"),
    (lambda: _dryden().psd(-1.0), ValueError, r"omega.*-1\.0"),
]


@pytest.mark.parametrize("make, exc, match", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_validation_names_the_field_and_value(make, exc, match):
    with pytest.raises(exc, match=match):
        make()


def test_module_conventions():
    assert set(wind_module.__all__) >= {"ConstantWind", "GustWind", "DrydenWind", "SumWind",
                                        "WindField", "low_altitude_turbulence"}
    for cls in (ConstantWind, GustWind, DrydenWind, SumWind):
        assert issubclass(cls, WindField) and dataclasses.is_dataclass(cls)
        assert cls.__dataclass_params__.frozen
    with pytest.raises(dataclasses.FrozenInstanceError):
        FIELDS["gust"].rise = 2.0
    v = FIELDS["constant"].values()
    v[0] = 99.0                                            # a copy
    assert FIELDS["constant"].values()[0] == 1.0
