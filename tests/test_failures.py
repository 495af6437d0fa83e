"""Nothing silently wrong: bad arguments fail before any work, naming the field and
the value; non-finite runs are divergence, never a number in a table or a cost;
an interrupted tuning says so.

Each numbered example of the reliability report that lives in scenarios, costs,
stepresponse, tables, tuning or plot is a test here (``item_N`` in its name), and
every "cryptic" class (numpy scalars, tilts beyond 90 deg, infinite references,
misspelled keys, bad counts) has one.  Oracles are outside the code under test:
the definitions (a run that left its bounds at the first step has no rise time),
numpy/scipy arithmetic done here by hand, and re-simulation of returned gains.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

import quadctl as qc
from quadctl import _validate as v
from quadctl.scenarios import Constant, Disturbance, Reference, Scenario, Sine, SmoothStep, Step
from quadctl.stepresponse import StepInfo, stepinfo
from quadctl.tables import compare

MODEL = qc.QuadrotorModel(ideal_actuators=True)
NUMPY_SCALARS = [np.int64(3), np.int32(3), np.float32(3.0), np.float64(3.0), np.array(3.0)]


# ---------------------------------------------------------------------------
# shared validators
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("x", NUMPY_SCALARS + [3, 3.0])
def test_real_accepts_python_and_numpy_scalars(x):
    out = v.real(x, "x")
    assert type(out) is float and out == 3.0


@pytest.mark.parametrize("x", [True, np.bool_(False), "3", 3 + 0j, [3.0], None, np.array([3.0])])
def test_real_rejects_non_real_naming_the_field(x):
    with pytest.raises(TypeError, match=r"^speed must be a real number, got"):
        v.real(x, "speed")


@pytest.mark.parametrize("x", [math.nan, math.inf, -math.inf, np.float32("nan"), np.float64("inf")])
def test_real_rejects_non_finite_unless_allowed(x):
    with pytest.raises(ValueError, match="speed"):
        v.real(x, "speed")
    kw = {"allow_nan": True} if math.isnan(x) else {"allow_inf": True}
    out = v.real(x, "speed", **kw)
    assert (math.isnan(out) and math.isnan(x)) or out == x


def test_positive_nonnegative_and_bounds():
    assert v.positive(np.float32(0.5), "dt") == 0.5
    assert v.nonnegative(0, "w") == 0.0
    for bad in (0, -1e-300, np.int64(-2)):
        with pytest.raises(ValueError, match=r"dt must be > 0"):
            v.positive(bad, "dt")
    with pytest.raises(ValueError, match=r"w must be >= 0, got -1.0"):
        v.nonnegative(-1, "w")
    with pytest.raises(ValueError, match=r"a must be <= 1"):
        v.real(1.5, "a", maximum=1)
    assert v.positive(math.inf, "duration", allow_inf=True) == math.inf


def test_count():
    assert v.count(np.int64(30), "popsize", minimum=2) == 30
    for bad in (2.0, True, "3", np.float64(3.0)):
        with pytest.raises(TypeError, match="popsize must be an integer"):
            v.count(bad, "popsize", minimum=2)
    with pytest.raises(ValueError, match=r"popsize must be an integer >= 2, got 1"):
        v.count(1, "popsize", minimum=2)


def test_choice_lists_the_choices():
    assert v.choice("log", "scale", ("linear", "log")) == "log"
    with pytest.raises(ValueError, match=r"scale must be one of \['linear', 'log'\], got 'lin'"):
        v.choice("lin", "scale", ("linear", "log"))
    with pytest.raises(ValueError, match="scale"):
        v.choice(["unhashable"], "scale", ("linear", "log"))


def test_mapping_keys_names_the_bad_key_and_the_valid_ones():
    assert v.mapping_keys({"b": 1}, "w", ["a", "b"]) == {"b": 1}
    with pytest.raises(ValueError, match=r"w: unknown key 'c'; valid keys are \['a', 'b'\]"):
        v.mapping_keys({"c": 1}, "w", ["a", "b"])
    up = {"A": "a", "B": "b"}
    assert v.mapping_keys({"A": 1}, "w", list(up), resolve=up.__getitem__) == {"a": 1}
    with pytest.raises(ValueError, match="'A' and 'a' name the same"):
        v.mapping_keys({"A": 1, "a": 2}, "w", list(up), resolve=lambda k: k.lower())
    with pytest.raises(TypeError, match="w must be a mapping"):
        v.mapping_keys([("a", 1)], "w", ["a"])


@pytest.mark.parametrize("bad", [[True, False], ["1", "2"], [1 + 1j, 2.0], {"a": "1"},
                                 {"a": True}, {"c": 1.0}, [1.0, 2.0, 3.0], {"a": math.nan}])
def test_named_vector_refuses_what_is_not_a_vector_of_real_numbers(bad):
    with pytest.raises(ValueError, match=r"^v"):
        v.named_vector(bad, [0.0, 0.0], ("a", "b"), "v")


def test_named_vector_takes_numpy_scalars():
    out = v.named_vector({"a": np.int64(2), "b": np.float32(0.5)}, [0.0, 0.0], ("a", "b"), "v")
    assert out.tolist() == [2.0, 0.5]


def test_finite_or_inf():
    out = v.finite_or_inf([0.5, math.nan, -math.inf, math.inf])
    assert out.tolist() == [0.5, math.inf, math.inf, math.inf]


# ---------------------------------------------------------------------------
# scenarios: rejected at construction, naming the field and the value
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("angle", [90, 91, -90, 180.0, np.float32(95), math.nan, math.inf])
def test_tilt_at_or_beyond_90_degrees_is_rejected(angle):
    with pytest.raises(ValueError, match="angle_deg"):
        Scenario.tilt(angle)


@pytest.mark.parametrize("state", ["phi", "theta"])
@pytest.mark.parametrize("value", [math.pi / 2, -1.6, 3.0])
def test_initial_tilt_beyond_90_degrees_is_rejected(state, value):
    with pytest.raises(ValueError, match=rf"Scenario.x0\['{state}'\].*90 deg"):
        Scenario(x0={state: value})
    x0 = np.zeros(12)
    x0[qc.model.STATE_NAMES.index(state)] = value
    with pytest.raises(ValueError, match=state):
        Scenario(x0=x0)


def test_yaw_is_not_a_tilt():
    # yaw has no singularity: any finite initial heading is fine
    assert Scenario(x0={"psi": 3.0}).initial_state()[4] == 3.0


@pytest.mark.parametrize("make, field", [
    (lambda: Sine(frequency=math.inf), "Sine.frequency"),          # item 2
    (lambda: Sine(amplitude=math.nan), "Sine.amplitude"),
    (lambda: Sine(offset=-math.inf), "Sine.offset"),
    (lambda: Constant(math.inf), "Constant.value"),
    (lambda: Step(final=math.inf), "Step.final"),
    (lambda: Step(time=math.nan), "Step.time"),
    (lambda: SmoothStep(duration=math.inf), "SmoothStep.duration"),
    (lambda: SmoothStep(duration=0.0), "SmoothStep.duration"),
    (lambda: Scenario(references={"z": math.inf}), "references"),
    (lambda: Scenario(references={"altitude": math.nan}), "references"),
    (lambda: Disturbance("z", math.inf), "Disturbance.magnitude"),
    (lambda: Disturbance("z", math.nan), "Disturbance.magnitude"),
    (lambda: Disturbance("z", 1.0, start=math.nan), "Disturbance.start"),
    (lambda: Disturbance("z", 1.0, start=math.inf), "Disturbance.start"),
    (lambda: Disturbance("z", 1.0, duration=0.0), "Disturbance.duration"),
    (lambda: Disturbance("z", 1.0, duration=math.nan), "Disturbance.duration"),
    (lambda: Scenario(t_final=0.0), "Scenario.t_final"),
    (lambda: Scenario(t_final=-1.0), "Scenario.t_final"),
    (lambda: Scenario(t_final=math.inf), "Scenario.t_final"),
    (lambda: Scenario(t_final=math.nan), "Scenario.t_final"),
    (lambda: Scenario(dt=0.0), "Scenario.dt"),
    (lambda: Scenario(dt=-1e-3), "Scenario.dt"),
    (lambda: Scenario(dt=math.inf), "Scenario.dt"),
    (lambda: Scenario(t_final=1.0, dt=2.0), "Scenario.t_final"),
    (lambda: Scenario(x0={"z": math.nan}), "Scenario.x0"),
    (lambda: Scenario(x0=[0.0] * 11 + [math.inf]), "Scenario.x0"),
    (lambda: Scenario(bounds={"z": 0.0}), "Scenario.bounds"),
    (lambda: Scenario(bounds={"z": math.nan}), "Scenario.bounds"),
])
def test_non_finite_or_out_of_range_scenario_fields_are_rejected(make, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make()


@pytest.mark.parametrize("make, key", [
    (lambda: Scenario(x0={"ph": 0.1}), "ph"),
    (lambda: Scenario(references={"rol": 0.1}), "rol"),
    (lambda: Scenario(bounds={"zz": 1.0}), "zz"),
])
def test_misspelled_scenario_keys_are_named(make, key):
    with pytest.raises(ValueError, match=rf"unknown key '{key}'; valid keys are \["):
        make()


def test_a_channel_given_twice_is_rejected():
    with pytest.raises(ValueError, match="'roll' and 'phi' name the same"):
        Scenario(references={"roll": 0.1, "phi": 0.2})


def test_bool_and_strings_are_not_numbers():
    with pytest.raises(TypeError, match="Constant.value"):
        Constant(True)
    with pytest.raises(TypeError, match="Sine.frequency"):
        Sine(frequency="1")
    with pytest.raises(TypeError, match="Scenario.dt"):
        Scenario(dt="0.001")


def test_user_reference_with_non_finite_parameters_is_rejected():
    @dataclasses.dataclass(frozen=True)
    class Ramp(Reference):
        slope: float = math.nan

        def values(self):
            return (self.slope,)

        def expression(self, t, q):
            return q[0] * t

    with pytest.raises(ValueError, match=r"references\['z'\]\.values\(\)\[0\]"):
        Scenario(references={"z": Ramp()})


def test_numpy_scalars_are_accepted_where_numbers_are():
    a = Scenario.tilt(np.float32(15.0), z0=np.int64(3), z_ref=np.float64(4.0),
                      t_final=np.int64(2), dt=np.float64(1e-3))
    b = Scenario.tilt(15.0, z0=3.0, z_ref=4.0, t_final=2.0, dt=1e-3)
    assert a.x0 == b.x0 and a.reference_values() == b.reference_values()
    assert a.t_final == b.t_final and a.n_steps == b.n_steps and a.name == b.name
    s = Scenario(references={"z": np.int64(4)},
                 disturbances=[Disturbance("z", np.float32(-1.0), start=np.int64(2),
                                           duration=np.float64(0.5))],
                 bounds={"z": np.int32(10)}, sample_and_hold=np.bool_(True))
    assert s.references["z"] == Constant(4.0) and s.disturbances[0].values() == (-1.0, 2.0, 0.5)
    assert s.bounds == {"z": 10.0} and s.sample_and_hold is True
    assert Sine(np.float32(0.5), np.int64(2)).values() == (0.5, 2.0, 0.0, 0.0)


def test_tilt_names_its_own_arguments():
    with pytest.raises(ValueError, match="Scenario.tilt: z0 must not be NaN"):
        Scenario.tilt(15, z0=math.nan)
    with pytest.raises(ValueError, match="Scenario.tilt: z_ref must be finite"):
        Scenario.tilt(15, z_ref=math.inf)
    with pytest.raises(TypeError, match="Scenario.tilt: name"):
        Scenario.tilt(15, name=3)


def test_reference_evaluation_checks_order_and_time():
    r = Sine(1.0, 0.25)
    assert r(np.float32(1.0), order=np.int64(0)) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="order must be an integer >= 0"):
        r(1.0, order=-1)
    with pytest.raises(TypeError, match="order must be an integer"):
        r(1.0, order=1.5)
    with pytest.raises(ValueError, match="t must be finite"):
        r([0.0, math.nan])


# ---------------------------------------------------------------------------
# costs
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("weights, exc, match", [
    ({"rol": 1.0}, ValueError, r"Cost.weights: unknown key 'rol'; valid keys are \['roll'"),
    ({"dx": 1.0}, ValueError, r"unknown key 'dx'"),      # a state, but not a channel
    ({"roll": -1.0}, ValueError, r"Cost.weights\['roll'\] must be >= 0"),
    ({"roll": math.nan}, ValueError, r"Cost.weights\['roll'\]"),
    ({"roll": math.inf}, ValueError, r"Cost.weights\['roll'\] must be finite"),
    ({"roll": "1"}, TypeError, r"Cost.weights\['roll'\] must be a real number"),
    ({"roll": 1.0, "phi": 2.0}, ValueError, "name the same"),
])
def test_cost_weights_are_checked(weights, exc, match):
    with pytest.raises(exc, match=match):
        qc.Cost(weights=weights)


def test_cost_effort_and_kind_are_checked():
    with pytest.raises(ValueError, match="Cost.effort must be >= 0"):
        qc.Cost(effort=-1)
    with pytest.raises(ValueError, match="Cost.effort"):
        qc.Cost(effort=math.nan)
    with pytest.raises(ValueError, match=r"Cost.kind must be one of \['ise'"):
        qc.Cost("isee")
    c = qc.Cost(weights={"roll": np.float32(1.0), "altitude": np.int64(2)}, effort=np.float64(0))
    assert c.weight_vector().tolist() == [1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def tilt_run():
    return qc.simulate(MODEL, qc.PID(), Scenario.tilt(15, t_final=1.0))


def test_cost_evaluate_needs_a_result():
    with pytest.raises(TypeError, match="Cost.evaluate needs a SimulationResult"):
        qc.Cost().evaluate(np.zeros(10))


def test_item_10_cost_evaluate_needs_no_np_trapezoid(tilt_run, monkeypatch):
    """numpy 1.24 (the floor) has no np.trapezoid; the integral is the trapezoid
    rule summed here by hand."""
    monkeypatch.delattr(np, "trapezoid", raising=False)
    c = qc.Cost("iae", weights={"roll": 1.0, "z": 0.5})
    r = tilt_run
    L = np.abs(r.reference("phi") - r["phi"]) + 0.5 * np.abs(r.reference("z") - r["z"])
    by_hand = float(np.sum(0.5 * (L[1:] + L[:-1]) * np.diff(r.t)))
    assert c.evaluate(r) == pytest.approx(by_hand, rel=1e-12)


# ---------------------------------------------------------------------------
# stepinfo and compare (items 2, 3, 8)
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def first_step_divergence():
    """A run that leaves its bounds in its first step: roll 1.5 rad turning at 500 rad/s
    passes 90 deg within 1 ms (the ``quadctl simulate --angle 91`` of the report, now
    that such a tilt is rejected at construction), on the Euler-angle model, which
    is singular there (the quaternion attitude of the default model is not)."""
    r = qc.simulate(qc.QuadrotorModel(attitude="euler"), qc.PID(),
                    Scenario(x0={"phi": 1.5, "dphi": 500.0}, t_final=1.0))
    assert r.diverged and r.t.size == 1
    return r


def test_a_run_that_starts_out_of_bounds_has_no_rise_time(tilt_run):
    r = qc.simulate(MODEL, qc.PID(), Scenario(x0={"z": 3.0}, bounds={"z": 1.0}, t_final=1.0))
    assert r.diverged and r.t.size <= 1
    assert all(i.unstable for i in stepinfo(r).values())
    tab = compare({"out": r, "good": tilt_run}, channels="z")
    assert all(isinstance(row[1], str) and isinstance(row[2], float) for row in tab.rows)


def test_item_3_stepinfo_on_a_run_that_diverged_at_its_first_step(first_step_divergence):
    r = first_step_divergence
    infos = stepinfo(r)
    assert set(infos) == {"phi", "theta", "psi", "z"}
    for info in infos.values():
        assert info.unstable and info.reason.startswith("unstable (t = ")
        assert f"{r.t_diverged:.3g}" in info.reason
        assert all(math.isnan(x) for x in info.to_dict().values())
    assert stepinfo(r, channel="roll").unstable
    with pytest.raises(ValueError, match="'rolll' is not in this result"):
        stepinfo(r, channel="rolll")


def test_item_3_one_diverged_run_never_kills_a_table(first_step_divergence, tilt_run):
    tabs = compare({"bad": first_step_divergence, "good": tilt_run})
    assert set(tabs) == {"phi", "theta", "psi", "z"}
    good = stepinfo(tilt_run)
    for ch, tab in tabs.items():
        assert tab.header[1:] == ("bad", "good")
        for row, metric in zip(tab.rows, ("SettlingTime", "RiseTime", "Overshoot",
                                           "SteadyStateError")):
            assert isinstance(row[1], str) and row[1].startswith("unstable (t = ")
            expected = good[ch][metric] * (qc.channels.channel(ch).scale
                                           if metric == "SteadyStateError" else 1.0)
            if math.isnan(expected):
                assert math.isnan(row[2])
            else:
                assert row[2] == pytest.approx(expected)
    long = compare({"bad": first_step_divergence, "good": tilt_run}, layout="long")
    assert all(isinstance(r[-1], str) for r in long.rows if r[0] == "bad")


class _Unflagged:
    """A result-like object whose samples turn NaN without ``diverged`` being set
    (the reliability report's NaN states that were not counted as divergence)."""

    channels = ("phi", "z")
    diverged = False
    t_diverged = None

    def __init__(self):
        self.t = np.linspace(0.0, 1.0, 101)
        self._y = {"phi": 0.2 * np.exp(-5 * self.t), "z": 3 + (1 - np.exp(-5 * self.t))}
        self._y["phi"][60:] = np.nan

    def __getitem__(self, name):
        return self._y[name]

    def reference(self, name):
        return np.full_like(self.t, 0.0 if name == "phi" else 4.0)


def test_item_2_compare_never_prints_a_number_for_a_non_finite_run():
    res = _Unflagged()
    info = stepinfo(res, channel="phi")
    assert info.unstable and info.t_unstable == pytest.approx(res.t[60])
    # the whole run is invalid from its first non-finite sample: z too
    assert stepinfo(res, channel="z").unstable
    for ch, tab in compare({"run": res}).items():
        assert all(isinstance(row[1], str) and "unstable (t = 0.6 s)" == row[1]
                   for row in tab.rows), ch
        assert "nan" not in tab.to_markdown().lower()


class _NoGoodSample(_Unflagged):
    """A diverged run with no good sample at all (its initial state was already bad)."""

    diverged = True
    t_diverged = 0.0

    def __init__(self):
        self.t = np.zeros(0)
        self._y = {"phi": np.zeros(0), "z": np.zeros(0)}

    def reference(self, name):
        return np.zeros(0)


def test_a_diverged_run_without_samples_is_unstable_everywhere(tilt_run):
    import matplotlib.pyplot as plt

    from quadctl.plot import plot_response

    empty = _NoGoodSample()
    assert all(i.unstable and i.reason == "unstable (t = 0 s)" for i in stepinfo(empty).values())
    tab = compare({"empty": empty, "good": tilt_run}, channels="z")
    assert all(row[1] == "unstable (t = 0 s)" and isinstance(row[2], float) for row in tab.rows)
    fig = plot_response({"empty": empty, "good": tilt_run}, channels=["roll", "z"])
    assert fig.axes[0].get_lines()[-1].get_label() == "reference"
    plt.close(fig)


def test_compare_shows_no_infinite_step_metric():
    bad = StepInfo(RiseTime=math.inf, SettlingTime=1.0, Overshoot=0.0, SteadyStateError=0.0,
                   channel="z")
    tab = compare({"r": bad}, channels="z")
    assert math.isnan(tab.rows[1][1]) and any("RiseTime" in n for n in tab.notes)
    assert tab.cells[1][1] == "n/a"


@pytest.mark.parametrize("kw, exc", [
    (dict(settling_threshold="0.02"), TypeError),
    (dict(settling_threshold=True), TypeError),
    (dict(settling_threshold=math.nan), ValueError),
    (dict(rise_limits=("0.1", "0.9")), ValueError),
    (dict(rise_limits="ab"), ValueError),
    (dict(rise_limits=(0.1, 0.5, 0.9)), ValueError),
])
def test_stepinfo_options_are_numbers(kw, exc):
    t = np.linspace(0.0, 5.0, 51)
    with pytest.raises(exc, match=next(iter(kw))):
        stepinfo(1 - np.exp(-t), t, **kw)
    assert stepinfo(1 - np.exp(-t), t, settling_threshold=np.float32(0.05),
                    rise_limits=(np.float64(0.1), np.float32(0.9))).settling_threshold == \
        pytest.approx(0.05)


@pytest.mark.parametrize("option", ["yfinal", "yinit"])
def test_item_8_misspelled_channel_key_is_named(tilt_run, option):
    with pytest.raises(ValueError, match=rf"{option}: unknown key 'rol'; valid keys are \[.*'roll'"):
        stepinfo(tilt_run, **{option: {"rol": 0.1}})
    with pytest.raises(ValueError, match="unknown key 'rol'"):
        tilt_run.stepinfo(**{option: {"rol": 0.1}})
    with pytest.raises(ValueError, match="unknown key 'rol'"):
        stepinfo(tilt_run, channel="z", **{option: {"rol": 0.1}})


def test_item_8_every_name_of_a_channel_is_a_valid_key(tilt_run):
    """The aliases reach the same channel: the result is the one of the state name."""
    ref = stepinfo(tilt_run, channel="phi", yfinal=0.01)
    for key in qc.channels.channel("roll").names:
        assert stepinfo(tilt_run, channel="phi", yfinal={key: 0.01}) == ref
    # a key for a channel not asked for is valid but unused
    assert stepinfo(tilt_run, channel="phi", yfinal={"z": 5.0}).yfinal == ref.yfinal - 0.01
    with pytest.raises(ValueError, match="name the same"):
        stepinfo(tilt_run, yfinal={"roll": 0.0, "phi": 0.0})
    with pytest.raises(TypeError, match="yfinal"):
        stepinfo(tilt_run, yfinal={"roll": "0"})


def test_item_8_named_columns_take_a_mapping_and_name_a_wrong_key():
    t = np.linspace(0.0, 5.0, 501)
    y = np.column_stack([1 - np.exp(-t), 2 * (1 - np.exp(-2 * t))])
    both = stepinfo(y, t, channel=["a", "b"], yfinal={"a": 1.0, "b": 2.0})
    assert both["a"] == stepinfo(y[:, 0], t, yfinal=1.0, channel="a")
    assert both["b"] == stepinfo(y[:, 1], t, yfinal=2.0, channel="b")
    with pytest.raises(ValueError, match=r"yfinal: unknown key 'c'; valid keys are \['a', 'b'\]"):
        stepinfo(y, t, channel=["a", "b"], yfinal={"c": 1.0})
    with pytest.raises(TypeError, match="mapping"):
        stepinfo(y[:, 0], t, yfinal={"a": 1.0})


def test_stepinfo_rejects_bool_options():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(TypeError, match="yfinal"):
        stepinfo(t, t, yfinal=True)


def test_compare_layout_is_a_choice(tilt_run):
    with pytest.raises(ValueError, match=r"layout must be one of \['wide', 'long'\]"):
        compare({"a": tilt_run}, layout="tall")


# ---------------------------------------------------------------------------
# tuning (item 1, NaN costs, arguments)
# ---------------------------------------------------------------------------

SPACE = {"roll_kp": (1, 100), "roll_kd": (1, 50)}
SC = Scenario.tilt(15, t_final=1.0)


def test_item_1_ctrl_c_during_tune_returns_the_best_so_far():
    def cb(intermediate_result):
        raise KeyboardInterrupt  # Ctrl-C after the first iteration

    with pytest.warns(RuntimeWarning, match=r"interrupted \(Ctrl-C\) after 8 simulations"):
        res = qc.tune(qc.PID(), SPACE, SC, method="pso", model=MODEL, popsize=4, maxiter=20,
                      rng=0, callback=cb)
    assert res.interrupted and not res.success
    assert res.n_simulations == 4 * 2  # the initial swarm and one iteration, not 20
    g = res.gains
    assert all(np.isfinite(g.to_vector()))
    assert 1 <= g.roll_kp <= 100 and 1 <= g.roll_kd <= 50
    # the reported cost is the cost of the returned gains (re-simulated)
    again = qc.evaluate_cost(MODEL, qc.PID(), SC, gains=g).cost[0]
    assert res.cost == pytest.approx(again, rel=1e-12)
    assert "INTERRUPTED" in repr(res)
    tab = res.table()
    assert "INTERRUPTED" in tab.caption and any("interrupted" in n for n in tab.notes)
    assert res.validation == {}


def test_item_1_ctrl_c_before_any_finite_cost_raises_keyboardinterrupt():
    """Interrupted in the first batch there is no best: the interruption goes on
    (no "PIDGains.roll_kp must be finite, got nan")."""

    def interrupted_pso(func, bounds, **kw):
        def first_batch_interrupted(X):
            raise KeyboardInterrupt

        return qc.pso(first_batch_interrupted, bounds, **kw)

    with pytest.raises(KeyboardInterrupt, match="before any candidate had a finite cost"):
        qc.tune(qc.PID(), SPACE, SC, method=interrupted_pso, model=MODEL, popsize=4,
                maxiter=3, rng=0)


def test_item_1_optimizer_that_lets_ctrl_c_through():
    """A user optimizer that does not catch KeyboardInterrupt: tune keeps what was
    evaluated."""
    pts = np.array([[10.0, 5.0], [60.0, 15.0]])

    def evaluate_then_interrupted(func, bounds, **kw):
        func(pts)
        raise KeyboardInterrupt

    with pytest.warns(RuntimeWarning, match="interrupted"):
        res = qc.tune(qc.PID(), SPACE, SC, method=evaluate_then_interrupted, model=MODEL,
                      popsize=4, maxiter=3, rng=0)
    costs = [qc.evaluate_cost(MODEL, qc.PID(), SC,
                              gains=qc.PIDGains().replace(roll_kp=p[0], roll_kd=p[1])).cost[0]
             for p in pts]
    k = int(np.argmin(costs))
    assert res.interrupted and res.optimizer_result.status == 3
    assert (res.gains.roll_kp, res.gains.roll_kd) == tuple(pts[k])
    assert res.cost == pytest.approx(costs[k], rel=1e-12)


def test_nan_cost_is_divergence_for_the_optimizer(monkeypatch):
    """A cost that comes back NaN (or -inf) reaches the optimizer as +inf."""
    import quadctl.tuning as tuning

    real = tuning.evaluate_cost

    def faulty(*args, **kw):
        r = real(*args, **kw)
        c = np.array(r.cost, dtype=float)
        c[0], c[1] = np.nan, -np.inf
        return dataclasses.replace(r, cost=c)

    monkeypatch.setattr(tuning, "evaluate_cost", faulty)
    seen = []

    def one_batch(func, bounds, **kw):
        X = np.array([[10.0, 5.0], [20.0, 5.0], [30.0, 5.0]])
        f = func(X)
        seen.append(f)
        return qc.OptimizeResult(x=X[int(np.argmin(f))], fun=float(np.min(f)), success=True,
                                 message="one batch")

    res = qc.tune(qc.PID(), SPACE, SC, method=one_batch, model=MODEL, popsize=3, maxiter=1,
                  validate=False)
    f = seen[0]
    assert f[0] == math.inf and f[1] == math.inf and np.isfinite(f[2])
    assert res.gains.roll_kp == 30.0 and math.isfinite(res.cost)


@pytest.mark.parametrize("kw, exc, match", [
    (dict(popsize=1), ValueError, "popsize must be an integer >= 2"),
    (dict(popsize=4.0), TypeError, "popsize must be an integer"),
    (dict(popsize=True), TypeError, "popsize"),
    (dict(maxiter=0), ValueError, "maxiter must be an integer >= 1"),
    (dict(workers=0), ValueError, "workers"),
    (dict(validate=-1.0), ValueError, "validate must be >= 0"),
    (dict(validate=math.nan), ValueError, "validate"),
    (dict(progress="yes"), TypeError, "progress"),
    (dict(callback=3), TypeError, "callback"),
    (dict(model="quad"), TypeError, "model"),
])
def test_tune_arguments_fail_before_any_work(kw, exc, match):
    with pytest.raises(exc, match=match):
        qc.tune(qc.PID(), SPACE, SC, **kw)


@pytest.mark.parametrize("space, exc, match", [
    ({"roll_kp": ("1", 10)}, TypeError, r"space\['roll_kp'\] low must be a real number"),
    ({"roll_kp": (1, math.nan)}, ValueError, r"space\['roll_kp'\] high"),
    ({"roll_kp": (1, 10, "lg")}, ValueError, r"scale must be one of \['linear', 'log'\]"),
    ({1: (1, 10)}, TypeError, "gain names must be str"),
])
def test_gain_space_is_checked(space, exc, match):
    with pytest.raises(exc, match=match):
        qc.GainSpace(space)


def test_gain_space_conversions_check_shapes_and_signs():
    s = qc.GainSpace({"roll_kp": (1, 100, "log"), "roll_kd": (0, 50)})
    with pytest.raises(ValueError, match=r"X must have shape \(n, 2\)"):
        s.to_gains([[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="roll_kp is on a log scale and must be positive"):
        s.from_gains([0.0, 1.0])
    np.testing.assert_allclose(s.to_gains(s.from_gains([[10.0, 3.0]])), [[10.0, 3.0]])


def test_tune_warns_when_no_candidate_had_a_finite_cost():
    def hopeless(func, bounds, **kw):
        X = np.array([[10.0, 5.0]])
        func(X)
        return qc.OptimizeResult(x=X[0], fun=math.inf, success=False, message="no finite cost")

    with pytest.warns(RuntimeWarning, match="no candidate had a finite cost"):
        res = qc.tune(qc.PID(), SPACE, SC, method=hopeless, model=MODEL, popsize=2, maxiter=1,
                      validate=False)
    assert res.cost == math.inf and not res.success


def test_gain_space_takes_numpy_scalars():
    s = qc.GainSpace({"roll_kp": (np.int64(1), np.float32(100), "log")})
    assert s.bounds == {"roll_kp": (1.0, 100.0, "log")}


# ---------------------------------------------------------------------------
# plot
# ---------------------------------------------------------------------------


def test_plot_checks_axes_and_styles(tilt_run):
    import matplotlib.pyplot as plt

    from quadctl.plot import plot_response

    fig, axes = plt.subplots(1, 2)
    try:
        with pytest.raises(ValueError, match=r"axes: 2 given for 4 channels"):
            plot_response({"a": tilt_run}, axes=axes)
        with pytest.raises(ValueError, match=r"styles: unknown key 'b'; valid keys are \['a'\]"):
            plot_response({"a": tilt_run}, styles={"b": {"color": "k"}})
        with pytest.raises(ValueError, match=r"layout must be one of"):
            plot_response({"a": tilt_run}, layout="row")
        with pytest.raises(TypeError, match=r"results\['a'\] must be a SimulationResult"):
            plot_response({"a": [1, 2, 3]})
    finally:
        plt.close("all")


def test_plot_a_run_that_diverged_at_its_first_step(first_step_divergence, tilt_run):
    import matplotlib.pyplot as plt

    from quadctl.plot import plot_response

    fig = plot_response({"bad": first_step_divergence, "good": tilt_run})
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert any(lab.startswith("bad: unstable (t = ") for lab in labels)
    plt.close(fig)


# ---------------------------------------------------------------------------
# the docs page on failure behaviour runs as written
# ---------------------------------------------------------------------------


def test_failures_page_examples_run():
    import doctest
    import pathlib
    import warnings

    page = pathlib.Path(__file__).resolve().parents[1] / "docs" / "failures.rst"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = doctest.testfile(str(page), module_relative=False, report=True,
                                  optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 10 and result.failed == 0


# -----------------------------------------------------------------------------
# objectives and parameters that used to pass without a word
# -----------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [None, "1.0"])
def test_an_objective_returning_no_number_is_a_type_error(bad):
    with pytest.raises(TypeError, match="real scalar"):
        qc.pso(lambda x: bad, [(0, 1), (0, 1)], popsize=4, maxiter=2, rng=0)


def test_an_objective_returning_minus_inf_is_refused():
    with pytest.raises(ValueError, match="-inf"):
        qc.pso(lambda x: -np.inf, [(0, 1), (0, 1)], popsize=4, maxiter=2, rng=0)
    with pytest.raises(ValueError, match="unbounded below"):
        qc.apso(lambda X: np.full(len(X), -np.inf), [(0, 1)], popsize=4, maxiter=2, rng=0,
                vectorized=True)


def test_omega_max_below_the_hover_speed_is_said():
    hover = qc.QuadrotorParams().hover_speed
    with pytest.warns(UserWarning, match="cannot hover"):
        qc.QuadrotorParams(omega_max=0.9 * hover)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        qc.QuadrotorParams(omega_max=1.1 * hover)


# ---------------------------------------------------------------------------
# the argument checks of the second pass: a message naming the argument
# ---------------------------------------------------------------------------
def _eight_run():
    from quadctl.controllers.position import PositionController

    tr = qc.hover((0.0, 0.0, 1.0), 0.3)
    return tr, qc.simulate(qc.QuadrotorModel(), PositionController(qc.PID()), tr.scenario())


@pytest.mark.parametrize("call, error, match", [
    (lambda tr, r: qc.steps([(0, 0, 1), (1, 0, 1)], rise=0), ValueError, "rise"),
    (lambda tr, r: qc.steps([(0, 0, 1), (1, 0, 1)], hold=-1), ValueError, "hold"),
    (lambda tr, r: qc.tracking_metrics(r, tr, t_from=float("nan")), ValueError, "t_from"),
    (lambda tr, r: qc.tracking_metrics({"a": r}, tr), TypeError, "tracking_table"),
    (lambda tr, r: qc.tracking_metrics(r, "eight"), TypeError, "trajectory"),
    (lambda tr, r: qc.PID(output_limits=[1, 2, 3]), TypeError, "output_limits"),
    (lambda tr, r: qc.PID(output_limits={"roll": 5.0}), TypeError, r"output_limits\['roll'\]"),
])
def test_second_pass_argument_checks_name_the_argument(call, error, match):
    tr, r = _eight_run()
    with pytest.raises(error, match=match):
        call(tr, r)


def test_one_disturbance_is_a_sequence_of_one():
    d = qc.Disturbance("fz", -0.5, start=1.0, duration=0.2)
    assert qc.Scenario(disturbances=d).disturbances == (d,)


def test_an_optimizer_callback_may_take_xk_as_scipy_allows():
    """scipy passes ``xk`` to a callback whose parameter is not named
    intermediate_result; a True return stops (as scipy's differential_evolution)."""
    seen = []

    def cb(xk):
        seen.append(np.array(xk))
        return len(seen) >= 2

    for opt in (qc.pso, qc.apso, qc.differential_evolution):
        seen.clear()
        res = opt(lambda x: float(np.sum(x**2)), [(-1, 1)] * 2, popsize=5, maxiter=20, rng=0,
                  callback=cb)
        assert len(seen) == 2 and seen[0].shape == (2,) and res.nit == 2
