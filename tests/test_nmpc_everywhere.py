"""The NMPC where every other law is: a Monte-Carlo campaign and a region of
attraction (in its digital loop), the embedded-cost table (the branch that runs
at hover counted, the generated step timed) and the report's beyond-the-thesis
section, at tiny sizes, each checked against an independent computation: a
campaign sample against one ``qc.simulate`` of its plant, a recovered flag
against the band check done by hand, the counted Riccati branch against the QP
solved by qrqp, the section's offsets against the campaign's final states."""

import math

import casadi as ca
import numpy as np
import pytest

import quadctl as qc
from quadctl import _compile
from quadctl.campaigns import Uniform, montecarlo, region_of_attraction
from quadctl.campaigns import roa as roa_module
from quadctl.ccode import step_function
from quadctl.channels import ATTITUDE_ALTITUDE, channel
from quadctl.controllers.base import REF_CHANNELS, RefView
from quadctl.embedded import OP_KINDS, embedded_cost, embedded_table
from quadctl.thesis import beyond
from quadctl.thesis import scenarios
from quadctl.thesis.scenarios import study_scenario, thesis_model
from quadctl.thesis.study import StudyConfig


@pytest.fixture(scope="module")
def nmpc():
    return scenarios.study_nmpc()      # the section's: one compiled loop for the whole file


@pytest.fixture(scope="module")
def nmpc_cost(nmpc):
    return embedded_cost(nmpc, thesis_model(), measure=False)


def _recovered_by_hand(r) -> bool:
    """Not diverged, and every attitude and altitude channel ends within
    max(2 % of its change, 0.01) of its reference (rad, m)."""
    if r.diverged:
        return False
    for c in ATTITUDE_ALTITUDE:
        s = channel(c).state
        y0, yf, end = r[s][0], r.reference(s)[-1], r[s][-1]
        if abs(end - yf) > max(0.02 * abs(yf - y0), 0.01):
            return False
    return True


# -- campaigns and regions of attraction -------------------------------------------
def test_a_campaign_sample_is_its_simulation(nmpc):
    """Each sample of a campaign of the NMPC (in its digital loop, believing the nominal
    mass) is the flight qc.simulate gives on that plant: same final state, and its
    success is the band check of that flight."""
    sc = study_scenario(15, t_final=5.0).replace(control=nmpc.digital_loop())
    mc = montecarlo(thesis_model(), nmpc, sc, 2, params={"mass": Uniform(0.64, 0.66)}, rng=3,
                    metrics=(), rotor=False)
    for b, scb in enumerate(mc.scenarios()):
        r = qc.simulate(thesis_model(), nmpc, scb)
        assert r.params.mass == mc.samples["mass"][b] and r.design_params.mass == 0.65
        idx = [channel(c).index for c in ATTITUDE_ALTITUDE]
        assert np.allclose(r.x[-1, idx], mc.final_state[b, idx], rtol=0, atol=1e-9)
        assert bool(mc.success[b]) == _recovered_by_hand(r)
    # the same seed and size draw the same plants for every law (the section's NMPC flies
    # the other laws' plants)
    pid = montecarlo(thesis_model(), qc.PID(), study_scenario(15, t_final=0.5), 2,
                     params={"mass": Uniform(0.64, 0.66)}, rng=3, metrics=(), rotor=False)
    assert np.array_equal(pid.samples["mass"], mc.samples["mass"])


def test_without_its_loop_the_error_says_how(nmpc):
    with pytest.raises(ValueError, match=r"control=quadctl\.DigitalLoop\(25\)"):
        montecarlo(thesis_model(), nmpc, study_scenario(15, t_final=1.0), 2)
    # a region stops before any run (the PID's too), naming the law and the fix
    with pytest.raises(ValueError, match=r"laws\['NMPC'\]: .*nmpc\.digital_loop\(\)"):
        region_of_attraction({"PID": qc.PID(), "NMPC": (thesis_model(), nmpc)}, roll=[0.0],
                             pitch=[0.0], scenario=study_scenario(0.0, t_final=1.0))


def test_region_of_attraction_flag_is_the_band_check_by_hand(nmpc, monkeypatch):
    """On the default template the NMPC flies in its own loop; a point's recovered flag
    is the band check of qc.simulate from that initial tilt."""
    template = study_scenario(0.0, t_final=4.0, name="hover 3 -> 4 m")
    monkeypatch.setattr(roa_module, "default_template", lambda t_final=10.0: template)
    roa = region_of_attraction({"NMPC": (thesis_model(), nmpc)}, roll=[0.0, 40.0],
                               pitch=[0.0], rotor=False)
    assert roa.recovered["NMPC"].shape == (1, 2)
    for j, roll in enumerate((0.0, 40.0)):
        x0 = np.asarray(template.initial_state(), dtype=float)
        x0[channel("roll").index] = math.radians(roll)
        r = qc.simulate(thesis_model(), nmpc,
                        template.replace(x0=tuple(x0), control=nmpc.digital_loop()))
        assert bool(roa.recovered["NMPC"][0, j]) == _recovered_by_hand(r), roll
        assert bool(roa.diverged["NMPC"][0, j]) == r.diverged


# -- the embedded cost -------------------------------------------------------------
def _hover_warm_start(nmpc, m):
    x0 = m.hover_state(z=3.0)[:12]
    Y = nmpc.hold_reference(x0)
    w, lam = nmpc.initial_guess(m, x0), np.zeros(nmpc.n_lam)
    for _ in range(5):
        sol = nmpc.rti(m, x0, Y, w, lam, shift=True)
        w, lam = sol.w, sol.lam
    return x0, Y, w, lam


def test_the_counted_branch_is_the_step_at_hover(nmpc, nmpc_cost):
    """The NMPC's counts are of its Riccati branch; at hover (warm started, where the
    step is timed) that branch is taken, and it is the QP's solution: qrqp, solving
    the same QP, gives the same step."""
    m = thesis_model()
    c = nmpc_cost
    assert c.counted == "riccati branch" and c.flops == sum(c.ops.values()) > 0
    assert c.ops["other"] == 0                                # no call left in the count
    assert c.solver_work == nmpc.qp_function(m).sz_w() and c.work > c.solver_work
    assert c.inputs == m.nx + nmpc.n_states + len(REF_CHANNELS) * RefView.ORDERS
    x0, Y, w, lam = _hover_warm_start(nmpc, m)
    k, p = nmpc.gains.to_vector(), m.params.to_vector()
    branch = nmpc.riccati_function(m)(x0, Y, w, lam, k, p)
    qp_only = qc.NMPC(horizon=nmpc.horizon, rate=nmpc.rate, riccati=False)
    solved = qp_only.rti_function(m)(x0, Y, w, lam, k, p)
    assert float(branch[5]) == 1.0                            # no rotor limit binds
    assert np.allclose(np.asarray(branch[0]), np.asarray(solved[0]), rtol=0, atol=1e-6)
    assert np.allclose(np.asarray(branch[1]), np.asarray(solved[1]), rtol=0, atol=1e-6)
    # far from hover the Riccati step leaves the limits: the flag says the branch is not taken
    far = np.array(Y)
    far[6] += 20.0
    assert float(nmpc.riccati_function(m)(x0, far, w, lam, k, p)[5]) == 0.0


def test_generated_step_of_a_discrete_law_keeps_its_next_state(nmpc):
    """step_function (what codegen emits) of the NMPC: xc_next is the RTI's shifted warm
    start, not xc + dt * xc_dot."""
    m = thesis_model()
    f = step_function(nmpc, m)
    x0, Y, w, lam = _hover_warm_start(nmpc, m)
    R = np.zeros((len(REF_CHANNELS), RefView.ORDERS))
    R[REF_CHANNELS.index("z"), 0] = 3.0
    u, xc_next = f(x0, np.concatenate([w, lam]), R)
    ref = nmpc.rti_function(m)(x0, Y, w, lam, nmpc.gains.to_vector(), m.params.to_vector())
    assert np.allclose(np.asarray(u), np.asarray(ref[0]), rtol=0, atol=1e-12)
    assert np.allclose(np.asarray(xc_next).ravel(),
                       np.concatenate([np.asarray(ref[1]).ravel(), np.asarray(ref[2]).ravel()]),
                       rtol=0, atol=1e-12)


class _CallsAFunction(qc.Controller):
    """Hover thrust through a Function kept as a call (never inlined)."""

    from dataclasses import dataclass as _dc

    @_dc(frozen=True)
    class G(qc.Gains):
        a: float = 1.0

    gains_type = G

    def law(self, model, x, xc, ref, k, pc):
        s = ca.SX.sym("s")
        twice = ca.Function("qc_test_twice", [s], [2 * s], {"never_inline": True})
        return qc.ControlLaw(ca.vertcat(k[0] * twice(x[6]), 0, 0, 0), ca.SX(0, 1))


def test_embedded_table_rows_of_laws_that_call_solvers(nmpc, nmpc_cost):
    m = thesis_model()
    other = embedded_cost(_CallsAFunction(), m, measure=False)
    assert other.flops is None and other.counted == "iterative" and other.ops == {}
    t = embedded_table({"PID": (qc.PID(), m), "NMPC": (nmpc, m),
                        "calls": (_CallsAFunction(), m)}, measure=False)
    rows = {r[0]: r for r in t.rows}
    assert list(rows["NMPC"])[:-1] == ["NMPC", *nmpc_cost.row()[1:-1]]   # time: n/a
    assert list(rows["calls"][1:2 + len(OP_KINDS)]) == ["iterative"] * (1 + len(OP_KINDS))
    assert "NMPC: its step calls a QP solver" in t.caption and "calls: its step calls" \
        in t.caption and "PID:" not in t.caption
    assert "iterative" in t.to_markdown()


@pytest.mark.slow       # the step's C (qrqp inside) is ~30,000 lines: ~20 s of gcc, cold
@pytest.mark.skipif(_compile.compiler() is None, reason="needs a C compiler")
def test_nmpc_step_is_timed():
    c = embedded_cost(scenarios.study_nmpc(), thesis_model(), repeat=10)
    assert c.time_ns > 0


# -- the beyond section ------------------------------------------------------------
def test_beyond_section_with_the_nmpc(monkeypatch):
    """The section on a tiny budget with the PID and the NMPC (a grid and a sample of its
    own, untuned): its row, its limited run in both limited columns, its robust cells
    saying why they are empty, the caption saying it is the digital one, and the text's
    altitude offsets the campaign's final states."""
    monkeypatch.setattr(beyond, "LAWS", ("PID", "NMPC"))
    monkeypatch.setattr(beyond, "T_FINAL", 4.0)
    monkeypatch.setitem(beyond.BUDGETS, "quick", beyond.BeyondBudget(
        2, (0.0, 40.0), 1, (2, 1), nmpc_samples=3, nmpc_angles=(0.0, 30.0), nmpc_tuned=False))
    s = beyond.section_beyond(StudyConfig(True, 2019, 1, (4, 2), (4, 1)), progress=False)
    t = s.tables["beyond the thesis"]
    rows = {r[0]: r for r in t.rows}
    assert set(rows) == {"PID", "NMPC"}
    head = list(t.header)
    lim, aware = (head.index(f"largest tilt, {a} (deg)") for a in beyond.ACTUATORS[1:])
    assert rows["NMPC"][lim] == rows["NMPC"][aware] and rows["PID"][aware] == "—"
    assert all(str(v).startswith("not tuned: ") for v in rows["NMPC"][-2:])
    assert rows["PID"][-1][0].isdigit()                       # the PID is tuned
    assert "digital loop at 25 Hz" in t.caption and "Its success: 3 plants" in t.caption
    assert "0, 30°" in t.caption
    # its region: its own grid, its limited run believes the plant's limits
    mine = next(r for r in s.regions if "NMPC, limited" in r.labels)
    assert list(mine.roll) == [0.0, 30.0] and "NMPC, limited" not in s.roa.labels
    mc = s.campaigns["NMPC"]
    assert mc.n == 3 and mc.scenario == "15 deg"
    zi = thesis_model().state_names.index("z")
    assert s.findings["altitude_offset"]["NMPC"] == pytest.approx(
        float(np.median(np.abs(mc.final_state[:, zi] - 4.0))), abs=0)
    text = next(b.value for b in s.content if b.kind == "text")
    assert f"NMPC {1000 * s.findings['altitude_offset']['NMPC']:.1f} mm" in text
    assert "so does the NMPC" in text
    off = {c: k for c, (k, _, _) in mc.failures.items() if k}
    assert f"Of the NMPC's 3 plants {int(mc.diverged.sum())} diverge" in text
    assert all(f"{c}: {k}" in text for c, k in off.items())
    assert {"Beyond: recoverable tilt", "Beyond: success and cost"} == set(s.figures)
    ticks = [tk.get_text() for tk in s.figures["Beyond: recoverable tilt"].axes[0]
             .get_xticklabels()]
    assert ticks == ["PID", "NMPC (25 Hz)"]



def test_robust_tuning_of_the_weights_starts_from_the_campaigns_cost(nmpc):
    """The NMPC's weights tuned over a campaign sample (as the quick budget's section
    does): the objective at its own weights is the sample's mean cost, and the tuned
    weights are NMPCWeights no worse on that objective."""
    from quadctl.campaigns import robust_tune
    from quadctl.tuning import GainSpace

    sc = study_scenario(15, t_final=3.0).replace(control=nmpc.digital_loop())
    sample = montecarlo(thesis_model(), nmpc, sc, 2, params=beyond.UNCERTAINTY, rng=5,
                        metrics=(), rotor=False)
    space = GainSpace(beyond._space(nmpc, "NMPC"))
    x0 = space.from_gains([[getattr(nmpc.gains, n) for n in space.names]])[0]
    rt = robust_tune(sample, space, popsize=2, maxiter=1, rng=0, workers=1, x0=x0)
    assert rt.initial_value == pytest.approx(float(np.mean(sample.cost)), rel=1e-12)
    assert isinstance(rt.gains, qc.NMPCWeights) and rt.value <= rt.initial_value
