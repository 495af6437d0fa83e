"""Tests for the channel vocabulary of quadctl.scenarios: references and
disturbances accept every name of a channel the channel table knows."""

from __future__ import annotations

import pytest

import quadctl as qc
from quadctl.channels import CHANNELS
from quadctl.model import DISTURBANCE_NAMES


# the force/torque each channel is pushed by: forces along the inertial axes for
# the positions, body torques about the roll/pitch/yaw axes for the angles
EXPECTED = {"roll": "tx", "pitch": "ty", "yaw": "tz", "altitude": "fz", "x": "fx", "y": "fy"}


@pytest.mark.parametrize("ch", CHANNELS, ids=lambda c: c.name)
def test_disturbance_accepts_every_name_of_a_channel(ch):
    for name in ch.names:
        assert qc.Disturbance(name, 1.0).channel == EXPECTED[ch.name]


def test_disturbance_axes_pass_through_and_bad_names_are_named():
    for d in DISTURBANCE_NAMES:
        assert qc.Disturbance(d, 1.0).channel == d
    with pytest.raises(ValueError, match="'wind'") as e:
        qc.Disturbance("wind", 1.0)
    assert "fz" in str(e.value) and "roll" in str(e.value)


@pytest.mark.parametrize("ch", CHANNELS, ids=lambda c: c.name)
def test_references_accept_every_name_of_a_channel(ch):
    for name in ch.names:
        sc = qc.Scenario(x0={}, references={name: 0.5}, t_final=1.0)
        assert sc.references[ch.state].values() == (0.5,)


def test_references_are_kept_for_every_channel_in_table_order():
    sc = qc.Scenario(x0={"z": 3.0}, t_final=1.0)
    assert tuple(sc.references) == tuple(c.state for c in CHANNELS)
    assert sc.references["z"].values() == (3.0,)
    with pytest.raises(ValueError, match="'bogus'"):
        qc.Scenario(x0={}, references={"bogus": 1.0})


def test_cost_weights_by_any_name():
    by_state = qc.Cost("ise", weights={"phi": 1.0, "z": 2.0})
    by_alias = qc.Cost("ise", weights={"roll": 1.0, "height": 2.0})
    assert by_state.weights == by_alias.weights
    assert by_alias.weight_vector().tolist() == [1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0]
    assert qc.Cost("ise", weights={"x": 1.0}).weight_vector().tolist() == [0, 0, 0, 0, 1, 0, 0]
    with pytest.raises(ValueError, match="'dx'"):
        qc.Cost("ise", weights={"dx": 1.0})
    with pytest.raises(ValueError, match="'bogus'"):
        qc.Cost("ise", weights={"bogus": 1.0})
