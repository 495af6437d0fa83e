"""Embedded cost of the laws: operation counts against hand counts."""

import math
import os
import warnings

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl import _compile
from quadctl.controllers.base import RefView
from quadctl.embedded import OP_KINDS, embedded_cost, embedded_table
from quadctl.tables import Table


def test_pid_counts_by_hand():
    """Per loop: e = r - y, e' = r' - y' (2 sub), Kp e + Ki xi + Kd e' (3 mul, 2 add);
    altitude adds + m g (1 add), cos(phi) cos(theta) (2 cos, 1 mul), the 0.2 floor
    (1 fmax) and the division (1 div); the integrators' update xi + dt e (1 mul,
    1 add per loop): 21 add/sub, 17 mul, 1 div, 2 trig, 1 select."""
    c = embedded_cost(qc.PID(loop_output="wrench"), qc.QuadrotorModel(), measure=False)
    assert c.ops == {"add/sub": 21, "mul": 17, "div": 1, "sqrt": 0, "trig": 2,
                     "exp/log/pow": 0, "compare/select": 1, "other": 0}
    assert c.flops == 42
    assert c.inputs == 12 + 4 + 6 * RefView.ORDERS  # states, integrators, reference matrix


def test_a_two_multiplication_law():
    class P2(qc.Controller):
        @dataclass_gains
        class G(qc.Gains):
            a: float = 1.5
            b: float = 3.0

        gains_type = G

        def law(self, model, x, xc, ref, k, pc):
            return qc.ControlLaw(ca.vertcat(k[0] * x[6], k[1] * x[0], 0, 0), ca.SX(0, 1))

    c = embedded_cost(P2(), qc.QuadrotorModel(), measure=False)
    assert c.flops == 2 and c.ops["mul"] == 2


def dataclass_gains(cls):
    from dataclasses import dataclass

    return dataclass(frozen=True)(cls)


def test_derived_laws_cost_more_and_time_is_measured():
    laws = {"PID": (qc.PID(), qc.QuadrotorModel()),
            "SMC": (qc.SlidingMode(), qc.QuadrotorModel()),
            "BS voltage": (qc.Backstepping(level="voltage"), qc.QuadrotorModel(actuation="voltage"))}
    costs = [embedded_cost(c, m, repeat=2000) for c, m in laws.values()]
    assert costs[0].flops < costs[1].flops < costs[2].flops
    if _compile.compiler() is None:
        assert all(math.isnan(c.time_ns) for c in costs)
    else:
        assert all(c.time_ns > 0 for c in costs)
    table = embedded_table(laws, measure=False)
    assert len(table.header) == 2 + len(OP_KINDS) + 4 and "BS voltage" in table.to_markdown()


def test_bad_input():
    with pytest.raises(TypeError, match="controller"):
        embedded_cost("pid", qc.QuadrotorModel())
    with pytest.raises(ValueError, match="repeat"):
        embedded_cost(qc.PID(), qc.QuadrotorModel(), repeat=0)
    assert np.isnan(embedded_cost(qc.PID(), qc.QuadrotorModel(), measure=False).time_ns)


def test_table_is_the_one_table_with_units():
    laws = {"PID": (qc.PID(), qc.QuadrotorModel()), "SMC": (qc.SlidingMode(), qc.QuadrotorModel())}
    t = embedded_table(laws, measure=False)
    assert isinstance(t, Table)
    assert t.headings[-3:] == ("work [doubles]", "C lines", "time per evaluation [ns]")
    pid, smc = (embedded_cost(c, m, measure=False) for c, m in laws.values())
    assert [row[1] for row in t.rows] == [pid.flops, smc.flops]
    assert 0 < pid.c_lines < smc.c_lines  # the generated function grows with the law
    assert "n/a" in t.to_markdown() and "SMC" in t.to_csv()


def test_no_side_effects_and_a_broken_cache_only_loses_the_timing(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("QUADCTL_CACHE", str(blocker / "cache"))
    reference = embedded_cost(qc.PID(), qc.QuadrotorModel(), measure=False)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        c = embedded_cost(qc.PID(), qc.QuadrotorModel(), repeat=7)
    assert os.getcwd() == str(work) and list(work.iterdir()) == []
    assert c.ops == reference.ops and c.c_lines == reference.c_lines
    assert math.isnan(c.time_ns)
    if _compile.compiler() is not None:
        assert [str(blocker / "cache") in str(w.message) for w in record
                if issubclass(w.category, RuntimeWarning)] == [True]
