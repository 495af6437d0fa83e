"""Plant versus controller parameters: ``params=`` (or ``Scenario(params=)``) is the
airframe that flies, ``design=`` what the controller believes; the default design
is the model's parameters, so the two older spellings are special cases."""

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl.cli import main
from quadctl.controllers.base import reference_input_names

LIGHT = qc.QuadrotorParams().replace(mass=0.55)
NOMINAL = qc.QuadrotorParams()


def _same(a, b):
    return np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u) and a.cost == b.cost


@pytest.fixture(scope="module")
def runs():
    m, c, sc = qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=2.0)
    return {
        "scenario params": qc.simulate(m, c, sc.replace(params=LIGHT)),
        "params": qc.simulate(m, c, sc, params=LIGHT),
        "params, nominal design": qc.simulate(m, c, sc, params=LIGHT, design=NOMINAL),
        "design model": qc.simulate(qc.QuadrotorModel(LIGHT), c, sc),
        "params and design": qc.simulate(m, c, sc, params=LIGHT, design=LIGHT),
        "scenario params and design": qc.simulate(m, c, sc.replace(params=LIGHT), design=LIGHT),
    }


def test_plant_only_change_is_the_scenario_params(runs):
    a = runs["scenario params"]
    assert _same(a, runs["params"]) and _same(a, runs["params, nominal design"])


def test_both_changed_is_the_controller_of_the_changed_model(runs):
    a = runs["design model"]
    assert _same(a, runs["params and design"]) and _same(a, runs["scenario params and design"])
    assert not _same(a, runs["params"])       # the design is not a no-op


def test_mismatch_in_the_result(runs):
    a = runs["params"]
    assert a.params == LIGHT and a.design_params == NOMINAL
    assert a.mismatch == {"mass": (0.55, 0.65)}
    assert "plant differs from design: mass 0.55 kg (design 0.65)" in repr(a)
    for k in ("design model", "params and design"):
        assert runs[k].design_params == LIGHT and runs[k].mismatch == {}
        assert "differs" not in repr(runs[k])


def test_the_design_is_what_the_law_believes():
    # a law that commands only the hover thrust it believes, m_design g: the plant,
    # level and without drag, accelerates at g (m_design / m_plant - 1), z = z0 + a t^2 / 2
    @dataclass(frozen=True)
    class NoGains(qc.Gains):
        pass

    class HoverFeedForward(qc.Controller):
        gains_type = NoGains

        def law(self, model, x, xc, ref, k, pc):
            P = model.param_dict(pc)
            return qc.ControlLaw(ca.vertcat(P["mass"] * P["g"], 0, 0, 0), ca.SX(0, 1))

    m, c = qc.QuadrotorModel(ideal_actuators=True), HoverFeedForward()
    sc = qc.Scenario(x0={"z": 3.0}, t_final=1.0)
    for plant, design in ((LIGHT, NOMINAL), (NOMINAL, LIGHT), (LIGHT, LIGHT)):
        r = qc.simulate(m, c, sc, params=plant, design=design)
        a = plant.g * (design.mass / plant.mass - 1.0)
        assert np.allclose(r["z"], 3.0 + 0.5 * a * r.t ** 2, rtol=0, atol=1e-9)


def test_batch_and_cost_take_the_design():
    m, c, sc = qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=1.0)
    one = qc.simulate(m, c, sc, params=LIGHT, design=LIGHT)
    batch = qc.simulate_batch(m, c, sc, params=[LIGHT, NOMINAL], design=LIGHT)
    assert _same(batch[0], one) and batch[1].mismatch == {"mass": (0.65, 0.55)}
    cost = qc.evaluate_cost(m, c, sc, params=LIGHT, design=LIGHT)
    assert math.isclose(float(cost.cost[0]), one.cost, rel_tol=1e-12)
    spec = qc.evaluate_cost(m, c, sc, params=LIGHT, design=LIGHT, specialize=True)
    assert math.isclose(float(spec.cost[0]), one.cost, rel_tol=1e-9)


@pytest.mark.parametrize("bad", ["light", {"mass": 0.55}, [LIGHT]])
def test_design_must_be_one_params(bad):
    with pytest.raises(TypeError, match="design must be a QuadrotorParams"):
        qc.simulate(qc.QuadrotorModel(), qc.PID(), qc.Scenario.tilt(15, t_final=0.1),
                    design=bad)


def test_design_checked_for_the_model():
    with pytest.raises(ValueError, match="design.Jr"):
        qc.simulate(qc.QuadrotorModel(actuation="voltage"), qc.Backstepping(),
                    qc.Scenario.tilt(15, t_final=0.1), design=NOMINAL.replace(Jr=0.0))


def test_scenario_repr_names_the_plant():
    assert "plant: mass=0.55 kg" in repr(qc.Scenario.tilt(15, params=LIGHT))
    assert "plant" not in repr(qc.Scenario.tilt(15))


def test_cli_mass_known_is_the_design(capsys):
    argv = ["simulate", "--angle", "15", "--t-final", "1", "--mass", "0.55"]
    assert main(argv) == 0
    unknown = capsys.readouterr().out
    assert main(argv + ["--mass-known"]) == 0
    known = capsys.readouterr().out
    assert "plant differs from design: mass 0.55 kg (design 0.65)" in unknown
    assert "differs" not in known
    m, c = qc.QuadrotorModel(), qc.PID.preset("apso")
    sc = qc.Scenario.tilt(15, t_final=1.0)
    for out, design in ((unknown, None), (known, LIGHT)):
        r = qc.simulate(m, c, sc, params=LIGHT, design=design)
        assert f"cost = {r.cost:.4g}" in out


def test_iosystem_design_is_params():
    # the hover thrust the nlsys commands at hover is what it believes: m_design g
    m = qc.QuadrotorModel()
    names = reference_input_names()
    inputs = np.r_[m.hover_state(z=4.0), np.zeros(len(names))]
    inputs[m.nx + names.index("ref_z")] = 4.0
    for kw in ({"design": LIGHT}, {"params": LIGHT}, {}):
        sys = qc.PID().as_iosystem(m, **kw)
        u = sys.output(0.0, np.zeros(sys.nstates), inputs)
        mass = kw.get("design", kw.get("params", NOMINAL)).mass
        assert math.isclose(u[0], mass * NOMINAL.g, rel_tol=1e-12)
    with pytest.raises(TypeError, match="not both"):
        qc.PID().as_iosystem(m, design=LIGHT, params=LIGHT)
    with pytest.raises(TypeError, match="design must be a QuadrotorParams"):
        qc.PID().as_iosystem(m, design={"mass": 1.0})
