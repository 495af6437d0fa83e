import dataclasses
import math

import numpy as np
import pytest

import quadctl as qc
from quadctl.params import PARAM_NAMES, QuadrotorParams


def test_table_3_1_defaults():
    p = qc.QuadrotorParams()
    # Table 3.1 of the thesis
    assert (p.Ixx, p.Iyy, p.Izz) == (7.5e-3, 7.5e-3, 1.3e-2)
    assert (p.arm_length, p.Jr, p.mass) == (0.23, 6e-5, 0.650)
    assert (p.Kf, p.Km, p.Rmot) == (3.13e-5, 7.5e-7, 0.6)


def test_motor_constant_reading_is_physical():
    p = qc.QuadrotorParams()
    # the table's 5.2 N m/A would give a microsecond motor; our reading gives ~0.1-0.3 s
    literal = p.replace(Kmot=5.2)
    assert literal.motor_time_constant < 1e-5
    assert 0.05 < p.motor_time_constant < 0.5
    r0, r1, r2, r3 = p.motor_coefficients
    w = p.hover_speed
    v_hover = (r0 + r1 * w + r2 * w**2) / r3
    assert 3.0 < v_hover < 12.0  # a 2S-3S LiPo


def test_hover_speed_analytic():
    p = qc.QuadrotorParams()
    assert p.hover_speed == pytest.approx(math.sqrt(0.65 * 9.81 / (4 * 3.13e-5)), rel=1e-14)


def test_replace_and_vector_roundtrip():
    p = qc.QuadrotorParams().replace(mass=0.55)
    assert p.mass == 0.55
    assert qc.QuadrotorParams.from_vector(p.to_vector()) == p
    assert p.to_vector().shape == (len(PARAM_NAMES),)


@pytest.mark.parametrize("name", ["mass", "Ixx", "Iyy", "Izz", "arm_length", "Kf"])
@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_nonpositive_rejected(name, bad):
    with pytest.raises(ValueError, match=name):
        qc.QuadrotorParams(**{name: bad})


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(qc.QuadrotorParams)])
def test_nan_rejected_everywhere(name):
    with pytest.raises(ValueError, match=name):
        qc.QuadrotorParams(**{name: float("nan")})


@pytest.mark.parametrize("name", [n for n in PARAM_NAMES
                                  if n not in ("omega_max", "omega_rate_max")])
def test_inf_rejected(name):
    with pytest.raises(ValueError, match=name):
        qc.QuadrotorParams(**{name: math.inf})


def test_type_and_unknown_field_errors():
    with pytest.raises(TypeError, match="mass"):
        qc.QuadrotorParams(mass="heavy")
    with pytest.raises(TypeError, match="wingspan"):
        qc.QuadrotorParams().replace(wingspan=1.0)
    with pytest.raises(ValueError, match="omega_max"):
        qc.QuadrotorParams(omega_min=100.0, omega_max=50.0)


def test_describe_lists_units():
    text = qc.QuadrotorParams().describe()
    assert "kg m^2" in text and "N s^2" in text
    p = qc.QuadrotorParams()
    v = p.to_vector()
    rate = PARAM_NAMES.index("omega_rate_max")
    assert np.all(np.isfinite(np.delete(v, rate))) and np.isinf(v[rate])
    # the default rotors: Table 3.1 at a thrust-to-weight ratio of 2
    assert p.thrust_to_weight == pytest.approx(2.0, rel=1e-12)
    assert p.omega_max == pytest.approx(math.sqrt(2 * 0.65 * 9.81 / (4 * 3.13e-5)), rel=1e-15)


def test_motor_coefficients_are_eq_3_24_on_floats_and_symbols():
    import casadi as ca
    from quadctl.params import motor_coefficients_of

    p = qc.QuadrotorParams(Ks=1e-4)
    r0, r1, r2, r3 = p.motor_coefficients
    # eq 3.24: Jr Om' = -Ks - Kmot^2/Rmot Om - Kr Om^2 + Kmot/Rmot v
    assert r0 == pytest.approx(p.Ks / p.Jr)
    assert r1 == pytest.approx(p.Kmot**2 / (p.Rmot * p.Jr))
    assert r2 == pytest.approx(p.Kr_motor / p.Jr)
    assert r3 == pytest.approx(p.Kmot / (p.Rmot * p.Jr))
    sym = ca.SX.sym("p", len(PARAM_NAMES))
    f = ca.Function("r", [sym], [ca.vertcat(*motor_coefficients_of(
        {n: sym[i] for i, n in enumerate(PARAM_NAMES)}))])
    np.testing.assert_allclose(np.asarray(f(p.to_vector())).ravel(), [r0, r1, r2, r3],
                               rtol=1e-15)


# -- the inertia of a rigid body (issue: Izz > Ixx + Iyy was accepted) -------
@pytest.mark.parametrize("J", [
    dict(Ixx=7.5e-3, Iyy=7.5e-3, Izz=1.6e-2),           # Izz > Ixx + Iyy
    dict(Ixx=2.1e-2, Iyy=7.5e-3, Izz=1.3e-2),           # Ixx > Iyy + Izz
    # diagonal entries that pass, a product that tilts the principal axes past the bound:
    # [[a, c, 0], [c, a, 0], [0, 0, b]] has eigenvalues a - c, a + c, b: 0.5e-3, 14.5e-3, 13e-3
    dict(Ixx=7.5e-3, Iyy=7.5e-3, Izz=1.3e-2, Ixy=7.0e-3),
])
def test_inertia_violating_the_triangle_inequality_is_refused(J):
    with pytest.raises(ValueError, match="triangle inequality"):
        QuadrotorParams(**J)


def test_flat_body_sits_on_the_bound():
    # a flat plate has Izz = Ixx + Iyy exactly; floating-point sums must not refuse it
    a, b = 0.1, 0.2
    QuadrotorParams(Ixx=a, Iyy=b, Izz=a + b)
    QuadrotorParams(Ixx=7.5e-3, Iyy=7.5e-3, Izz=1.3e-2, Ixy=1.0e-3)  # eigenvalues 6.5e-3, 8.5e-3, 1.3e-2
