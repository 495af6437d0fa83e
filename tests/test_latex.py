"""LaTeX of derived laws: exact strings for small expressions (written by hand
from the usual conventions) and validity under matplotlib's mathtext parser."""

import casadi as ca
import matplotlib
import pytest

matplotlib.use("Agg")
from matplotlib.mathtext import MathTextParser  # noqa: E402

import quadctl as qc  # noqa: E402
from quadctl.latex import symbol_latex, to_latex  # noqa: E402

phi, dphi, Ixx, c = (ca.SX.sym(n) for n in ("phi", "dphi", "Ixx", "roll_c"))


@pytest.mark.parametrize("expr,expected", [
    (phi - dphi, r"\phi - \dot{\phi}"),
    (phi - (dphi - phi), r"\phi - \left(\dot{\phi} - \phi\right)"),
    (c * (phi + dphi), r"c_{\phi} \, \left(\phi + \dot{\phi}\right)"),
    (dphi / Ixx, r"\frac{\dot{\phi}}{I_{xx}}"),
    (-phi * dphi, r"-\phi \, \dot{\phi}"),
    (ca.sign(phi) + ca.fmax(dphi, 0.2), r"\operatorname{sign}\left(\phi\right) + "
                                        r"\max\left(\dot{\phi}, 0.2\right)"),
    (ca.sqrt(ca.fabs(phi)), r"\sqrt{\left|\phi\right|}"),
])
def test_small_expressions(expr, expected):
    assert to_latex(expr) == expected


def test_symbol_names():
    assert symbol_latex("dddtheta_d") == r"\dddot{\theta}_d"
    assert symbol_latex("altitude_k1") == "k_{1,z}"
    assert symbol_latex("a3_psi") == r"a_{3,\psi}"


def test_every_channel_gets_its_symbol_and_parses():
    """Gains and states of every channel of the channel table (x and y included)
    are named with the channel's symbol, and the result is valid mathtext."""
    from quadctl.channels import CHANNELS

    parser = MathTextParser("path")
    for ch in CHANNELS:
        assert symbol_latex(f"{ch.name}_kp") == f"k_{{p,{ch.symbol}}}"
        assert symbol_latex(f"{ch.name}_c") == f"c_{{{ch.symbol}}}"
        assert symbol_latex(f"dd{ch.state}_d") == rf"\ddot{{{ch.symbol}}}_d"
        for name in (f"{ch.name}_k2", f"d{ch.state}", f"a1_{ch.state}"):
            parser.parse(f"${symbol_latex(name)}$")


@pytest.mark.parametrize("law", [qc.SlidingMode(), qc.Backstepping(level="wrench")],
                         ids=["smc", "backstepping"])
def test_derived_laws_are_valid_math(law):
    parser = MathTextParser("path")
    for ch in ("roll", "pitch", "yaw", "altitude"):
        text = law.latex(ch)
        parser.parse(f"${text}$")  # raises on invalid TeX


def test_errors():
    with pytest.raises(TypeError, match="derived expression"):
        qc.PID().latex("roll")
    with pytest.raises(ValueError, match="scalar"):
        to_latex(ca.SX.sym("v", 2))
