"""One reading of the backstepping flown everywhere.

The reading study chooses the backstepping's reading from Tables 5.6-5.9
(eqs 4.34-4.40 with ``A5 = I`` on eq 3.24's motors with no supply limit);
the sections after 5.3 (the comparison, the embedded cost, beyond the thesis,
the digital loop) must fly that reading, its gains including ``A5`` and, where
the section flies the thesis's plant, its supply, not the controller's preset
``A5 = 10 I`` on a 0 V floor.  Oracles: Table 5.10's ``A1..A4`` and the
reading's own statement (``a5="unit"``: ``A5 = diag(1, 1, 1, 1)``;
``supply="unbounded"``: eq 3.24 with the voltages not clipped).  The sections
are stopped at their first backstepping run, so no section is simulated.
"""

from __future__ import annotations

import pytest

from quadctl.controllers.backstepping import Backstepping
from quadctl.thesis import beyond, digital, study
from quadctl.thesis import readings as rd
from quadctl.thesis.published import GAIN_TABLES

CHOSEN = rd.REPRODUCTION["backstepping"]
OTHER = CHOSEN.replace(a5="preset", supply="0 V floor")   # a reading the study did not choose


class _Stop(Exception):
    pass


def _same_law(ctrl, reading):
    want = reading.controller()
    assert isinstance(ctrl, Backstepping)
    assert ctrl.structure_key() == want.structure_key()
    assert ctrl.gains == want.gains


def _a5(ctrl):
    g = ctrl.gains
    return (g.a5_1, g.a5_2, g.a5_3, g.a5_4)


def test_the_chosen_reading_states_its_gains_and_plant():
    g = CHOSEN.controller().gains
    t510 = GAIN_TABLES["5.10"]
    assert (g.a1_phi, g.a2_phi, g.a3_psi, g.a4_z) == (t510["A1"][0], t510["A2"][0],
                                                       t510["A3"][0], t510["A4"][1])
    assert _a5(CHOSEN.controller()) == (1.0, 1.0, 1.0, 1.0)
    assert CHOSEN.plant_options() == {"actuation": "voltage", "ideal_actuators": True}
    assert _a5(OTHER.controller()) == (10.0, 10.0, 10.0, 10.0)
    assert OTHER.plant_options() == {"actuation": "voltage", "ideal_actuators": False}
    # the study's defaults are the chosen reading; a reading given is flown as given
    assert study.flown_readings()["backstepping"] == CHOSEN
    assert study.flown_readings({"backstepping": OTHER})["backstepping"] == OTHER
    # law options alone keep the chosen reading's plant options
    r = study.flown_readings({"backstepping": CHOSEN.law_options()})["backstepping"]
    assert r.controller().gains == CHOSEN.controller().gains
    assert r.plant_options() == CHOSEN.plant_options()


@pytest.mark.parametrize("reading", [CHOSEN, OTHER], ids=["chosen", "other"])
def test_the_comparison_flies_the_reading_s_law_and_plant(monkeypatch, reading):
    seen, real = [], study.simulate_batch

    def fake_batch(model, ctrl, scenarios, **kw):   # stops at the first backstepping
        label = kw["labels"][0]
        seen.append((label, model, ctrl))
        if label == "Backstepping":
            raise _Stop
        return real(model, ctrl, scenarios, **kw)

    monkeypatch.setattr(study, "simulate_batch", fake_batch)
    with pytest.raises(_Stop):
        study.section_comparison(study.StudyConfig.make(quick=True),
                                 readings={"backstepping": reading})
    label, model, ctrl = seen[-1]
    _same_law(ctrl, reading)
    want = reading.model()
    assert (model.actuation, model.ideal_actuators) == (want.actuation, want.ideal_actuators)
    assert model.structure_key() == want.structure_key()


def test_the_embedded_cost_counts_the_reading_s_law(monkeypatch):
    import quadctl.embedded as emb

    got = {}

    def fake_table(laws):
        got.update(laws)
        raise _Stop

    monkeypatch.setattr(emb, "embedded_table", fake_table)
    for reading in (CHOSEN, OTHER):
        with pytest.raises(_Stop):
            study.section_embedded(readings={"backstepping": reading})
        ctrl, model = got["Backstepping, voltage level (Table 5.10)"]
        _same_law(ctrl, reading)
        assert model.ideal_actuators == reading.model().ideal_actuators


def test_beyond_and_the_digital_loop_fly_the_reading_s_law():
    for reading in (CHOSEN, OTHER):
        given = {"backstepping": reading}
        ctrl, aware, voltage = beyond._laws(given)["Backstepping"]
        _same_law(ctrl, reading)
        assert aware.gains == reading.controller().gains and aware.saturation == "priority"
        assert voltage
        ctrl, _, _ = digital._laws(given)["Backstepping"]
        _same_law(ctrl, reading)
        (label, rec, _eight), *_ = digital._tasks(given, 0, digital.BUDGETS["quick"],
                                                  "Backstepping")
        _same_law(rec[1], reading)
    assert _a5(beyond._laws(None)["Backstepping"][0]) == (1.0, 1.0, 1.0, 1.0)
