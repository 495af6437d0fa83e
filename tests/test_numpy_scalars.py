"""numpy scalars are numbers: every public numeric argument takes ``np.float64``,
``np.float32`` and ``np.int64`` as it takes Python's ``float`` and ``int``.

The public callables of ``quadctl``'s namespace are enumerated from their
signatures (every parameter whose default is an ``int`` or a ``float``); each is
called once with its Python value and once per numpy type.  The oracle is the
Python call: where it is accepted, the numpy one must be too (docs/failures.rst
says so).  A callable that needs arguments gets small ones here; one that
cannot run in the default tier (an animation) is listed in ``SKIP`` with why.
"""

from __future__ import annotations

import inspect

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl.campaigns import Uniform
from quadctl.controllers.position import PositionController
from quadctl.thesis.scenarios import thesis_model

SKIP = {
    "animate": "writes a GIF or MP4 (its fps is checked by the shared is_int, as the others)",
    "DerivedLaw": "a base class (SlidingMode and Backstepping cover its arguments)",
    "Trajectory": "built from expressions (the constructors below cover its duration)",
    "EmbeddedCost": "a record that embedded_cost fills",
    "StepInfo": "a record that stepinfo fills",
}


def _small_run():
    return qc.simulate(thesis_model(), qc.PID(loop_output="wrench"),
                       qc.Scenario.tilt(15, t_final=0.2))


def _fixtures(tmp_path):
    """Callable name -> the arguments it needs (small budgets)."""
    run = _small_run()
    hover = qc.hover((0.0, 0.0, 1.0), 1.0)
    tr_run = qc.simulate(qc.QuadrotorModel(), PositionController(qc.PID()),
                         hover.scenario())
    short = qc.Scenario.tilt(15, t_final=0.05)
    sample = qc.montecarlo(qc.QuadrotorModel(), qc.PID(), short, n=2, rng=0, workers=1,
                           params={"mass": Uniform(0.6, 0.7)})
    space = {"roll_kp": (1.0, 10.0)}
    return {
        "PositionController": dict(inner=qc.PID()),
        "Disturbance": dict(channel="fz", magnitude=0.1),
        "steps": dict(points=[(0, 0, 1), (1, 0, 1)]),
        "waypoints": dict(points=[(0, 0, 1), (1, 0, 1)], speed=1.0),
        "stepinfo": dict(data=run),
        "compare": dict(results={"run": run}),
        "input_response": dict(model=qc.QuadrotorModel(), T=np.linspace(0.0, 0.01, 3),
                               U=np.tile(qc.QuadrotorModel().hover_input(), (3, 1))),
        "pso": dict(func=lambda x: float(np.sum(np.square(x))), bounds=[(-1, 1)] * 2,
                    popsize=4, maxiter=2, rng=0),
        "apso": dict(func=lambda x: float(np.sum(np.square(x))), bounds=[(-1, 1)] * 2,
                     popsize=4, maxiter=2, rng=0),
        "differential_evolution": dict(func=lambda x: float(np.sum(np.square(x))),
                                       bounds=[(-1, 1)] * 2, popsize=5, maxiter=2, rng=0),
        "tune": dict(controller=qc.PID(loop_output="wrench"), space=space, scenarios=short,
                     model=thesis_model(), popsize=2, maxiter=1, rng=0, workers=1),
        "tracking_metrics": dict(result=tr_run, trajectory=hover),
        "tracking_table": dict(results=[tr_run], trajectory=hover),
        "channel_tf": dict(model=thesis_model(), channel="roll"),
        "pidtune": dict(phase_margin=60.0, popsize=2, maxiter=1, t_final=0.5, rng=0,
                        workers=1),
        "embedded_cost": dict(controller=qc.PID(), model=qc.QuadrotorModel(), measure=False,
                              repeat=10),
        "to_latex": dict(expr=ca.SX.sym("x") ** 2),
        "codegen": dict(controller=qc.PID(), path=tmp_path / "pid.c"),
        "montecarlo": dict(model=qc.QuadrotorModel(), controller=qc.PID(), scenario=short, n=2,
                           rng=0, workers=1),
        "robust_tune": dict(sample=sample, space=space, popsize=2, maxiter=1, rng=0,
                            workers=1),
    }


def _numeric_parameters():
    out = []
    for name in qc.__all__:
        obj = getattr(qc, name)
        if not callable(obj) or name in SKIP:
            continue
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            continue
        for p in sig.parameters.values():
            if isinstance(p.default, (int, float)) and not isinstance(p.default, bool):
                out.append((name, p.name, p.default))
    return out


PARAMETERS = _numeric_parameters()


def test_the_enumeration_finds_the_arguments_of_the_report():
    """The classes the issue named (PID derivative_filter has a None default and is
    checked below, PositionController tilt_max, tracking_metrics tolerance, codegen
    dt, circle laps, montecarlo chunk_size) are among the enumerated ones."""
    found = {(n, p) for n, p, _ in PARAMETERS}
    for item in [("PositionController", "tilt_max"), ("tracking_metrics", "tolerance"),
                 ("codegen", "dt"), ("circle", "laps"), ("montecarlo", "chunk_size")]:
        assert item in found
    assert len(PARAMETERS) > 150


def test_every_public_numeric_argument_takes_numpy_scalars(tmp_path):
    fixtures = _fixtures(tmp_path)
    failures, works = [], {}
    for name, param, default in PARAMETERS:
        obj = getattr(qc, name)
        base = dict(fixtures.get(name, {}))
        value = base.get(param, default)
        if name not in works:    # the Python call is the oracle: it must work first
            try:
                obj(**base)
                works[name] = True
            except Exception as e:
                works[name] = False
                failures.append(f"{name}() with its fixture: {type(e).__name__}: {e}")
        if not works[name]:
            continue
        kinds = ((np.int64,) if isinstance(value, int) else
                 (np.float64, np.float32) if np.isfinite(value) and np.float32(value) == value
                 else (np.float64,))
        for kind in kinds:
            if name == "codegen":
                base["path"] = tmp_path / f"pid_{param}_{kind.__name__}.c"
            try:
                obj(**{**base, param: kind(value)})
            except Exception as e:
                failures.append(f"{name}({param}={kind.__name__}({value!r})): "
                                f"{type(e).__name__}: {e}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("build", [
    lambda v: qc.PID(derivative_filter=v),
    lambda v: qc.SlidingMode(boundary_layer={"roll": v}),
    lambda v: qc.Backstepping(rotor_guard=v / 200),
    lambda v: qc.SlidingMode(tilt_guard=v / 200),
], ids=["PID.derivative_filter", "SlidingMode.boundary_layer[roll]", "Backstepping.rotor_guard",
        "SlidingMode.tilt_guard"])
@pytest.mark.parametrize("kind", [float, np.float64, np.float32, np.int64])
def test_the_arguments_without_a_numeric_default_take_numpy_scalars(build, kind):
    build(kind(100))


@pytest.mark.parametrize("bad", [True, np.bool_(True), "1", 1 + 0j])
def test_bools_strings_and_complex_are_still_refused(bad):
    with pytest.raises((TypeError, ValueError), match="derivative_filter"):
        qc.PID(derivative_filter=bad)
    with pytest.raises((TypeError, ValueError), match="laps"):
        qc.circle(1.0, 4.0, laps=bad)
