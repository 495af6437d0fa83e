"""The rolls: one compiled C loop per closed-loop structure, the horizon an argument.

Oracles: CasADi's virtual machine running the same step (the compiled code
is the same IEEE operations in the same order, without FMA contraction, so
the two agree bit for bit), the same roll asked for a single run or a
batch, over threads, for a shorter horizon, and for the final state only.
"""

import numpy as np
import pytest

import quadctl as qc
from quadctl import _compile
from quadctl.controllers.position import PositionController
from quadctl.simulation import closed_loop
from quadctl.simulation.runs import _prepare
from quadctl.trajectories import figure_eight

needs_cc = pytest.mark.skipif(_compile.compiler() is None, reason="no C compiler")


def _cases():
    tr = figure_eight(2.0, 1.0, 8.0, warmup=2.0, laps=1)
    return [("PID tilt", qc.PID(), qc.Scenario.tilt(15, t_final=0.6)),
            ("PID tilt, held", qc.PID(),
             qc.Scenario.tilt(15, t_final=0.6).replace(sample_and_hold=True)),
            pytest.param("backstepping figure-eight",
                         PositionController(qc.Backstepping(level="wrench")),
                         tr.scenario(t_final=0.6), marks=pytest.mark.slow)]  # 7-9 s cold


@needs_cc
@pytest.mark.parametrize("name, ctrl, sc", _cases(), ids=lambda v: v if isinstance(v, str) else "")
def test_the_compiled_loop_computes_what_the_vm_computes(name, ctrl, sc):
    model = qc.QuadrotorModel()
    c = qc.simulate(model, ctrl, sc, backend="c")
    v = qc.simulate(model, ctrl, sc, backend="vm")
    assert (c.backend, v.backend) == ("c", "vm")
    assert len(c.t) == len(v.t) == round(sc.t_final / sc.dt) + 1
    for a in ("x", "xc", "u", "wrench", "omega", "references", "disturbance"):
        np.testing.assert_array_equal(getattr(c, a), getattr(v, a), err_msg=a)
    assert c.cost == v.cost and c.diverged == v.diverged
    # the final-state roll (the states a cost can see) gives the trajectory's cost
    k = qc.evaluate_cost(model, ctrl, sc, gains=[ctrl.gains] * 5, backend="c")
    kv = qc.evaluate_cost(model, ctrl, sc, gains=[ctrl.gains] * 5, backend="vm")
    assert (k.backend, kv.backend) == ("c", "vm")
    np.testing.assert_array_equal(k.cost, np.full(5, c.cost))
    np.testing.assert_array_equal(kv.cost, k.cost)
    ok = np.isfinite(k.final_state[0])
    np.testing.assert_array_equal(k.final_state[:, ok], np.tile(c.x[-1][ok], (5, 1)))


@needs_cc
def test_one_library_serves_every_horizon_and_step():
    """A shorter horizon is the first samples of a longer one; another ``dt`` needs
    no other library either (the step is a number of the loop)."""
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=0.5)
    long = qc.simulate(model, qc.PID(), sc, backend="c")
    roll = closed_loop(model, qc.PID(), sc).traj_roll
    builds = roll._library()
    short = qc.simulate(model, qc.PID(), sc.replace(t_final=0.2), backend="c")
    coarse = qc.simulate(model, qc.PID(), sc.replace(dt=2e-3), backend="c")
    assert closed_loop(model, qc.PID(), sc.replace(t_final=0.2, dt=2e-3)).traj_roll is roll
    assert roll._library() is builds  # no second build
    n = len(short.t)
    np.testing.assert_array_equal(short.x, long.x[:n])
    np.testing.assert_array_equal(short.u[:-1], long.u[:n - 1])
    assert len(coarse.t) == 251 and coarse.t[-1] == pytest.approx(0.5)
    vm = qc.simulate(model, qc.PID(), sc.replace(dt=2e-3), backend="vm")
    np.testing.assert_array_equal(coarse.x, vm.x)


@needs_cc
def test_a_batch_repeats_the_single_runs_bit_for_bit_on_any_number_of_threads():
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=0.3)
    p = qc.QuadrotorParams()
    params = [p, p.replace(mass=0.6), p.replace(mass=0.55, Ixx=8e-3)]
    one = [qc.simulate(model, qc.PID(), sc, params=q) for q in params]
    for w in (1, 2, 3):
        rs = qc.simulate_batch(model, qc.PID(), sc, params=params, workers=w)
        for a, b in zip(rs, one):
            np.testing.assert_array_equal(a.x, b.x)
            np.testing.assert_array_equal(a.u, b.u)
    for w in (1, 2):
        c = qc.evaluate_cost(model, qc.PID(), sc, params=params * 3, workers=w)
        np.testing.assert_array_equal(c.cost, [r.cost for r in one] * 3)


@needs_cc
@pytest.mark.parametrize("engine", ["c", "vm"])
def test_a_bound_stops_only_the_runs_above_it(engine):
    """Runs at or below their bound are computed exactly; a stopped run reports a
    running cost above its bound, a lower bound of its full cost."""
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=1.0)
    gains = [qc.PIDGains.preset(n) for n in ("trial_and_error", "pso", "apso")] * 2
    full = qc.evaluate_cost(model, qc.PID(), sc, gains=gains, specialize=True, backend=engine)
    bound = np.r_[full.cost[:3] * 0.5, full.cost[3:] * 1.01]
    part = qc.evaluate_cost(model, qc.PID(), sc, gains=gains, specialize=True, backend=engine,
                            stop_above=bound)
    np.testing.assert_array_equal(part.cost[3:], full.cost[3:])
    assert (part.cost[:3] > bound[:3]).all() and (part.cost[:3] <= full.cost[:3]).all()
    assert not part.diverged.any()
    # specialized (numbers built in) and general rolls: the same runs, to rounding
    general = qc.evaluate_cost(model, qc.PID(), sc, gains=gains, backend=engine)
    np.testing.assert_allclose(general.cost, full.cost, rtol=1e-12)


@pytest.mark.slow       # 4 s: the compiled and the VM run of every column
@needs_cc
def test_a_run_frozen_at_a_rejected_step_matches_the_vm_in_every_column():
    """After divergence a trajectory repeats its frozen sample, as on the VM."""
    model = qc.QuadrotorModel()
    tr = figure_eight(2.0, 1.0, 8.0, warmup=2.0, laps=1)
    # a state bound stops the run mid-flight (the first sample with |x| > 2 cm)
    sc = tr.scenario(t_final=1.5).replace(bounds={"x": 0.02})
    ctrl = PositionController(qc.Backstepping(level="wrench"))
    r = qc.simulate(model, ctrl, sc)
    assert r.diverged and 0.5 < r.t_diverged < 1.4, r.t_diverged
    cl, B, Z0, K, P, PC, S, *_ = _prepare(model, ctrl, sc, None, None, None, None, "auto")
    roll = cl.traj_roll
    consts = [K, P, PC, S]
    Zc, Yc, ec = roll.run(Z0, consts, sc.n_steps, backend="c")
    Zv, Yv, ev = roll.run(Z0, consts, sc.n_steps, backend="vm")
    assert (ec, ev) == ("c", "vm")
    np.testing.assert_array_equal(Zc, Zv)
    np.testing.assert_array_equal(Yc, Yv)
    n = len(r.t)
    lay = cl.state_layout
    frozen = Zc[0, n:, lay["x"]]
    assert np.array_equal(frozen, np.repeat(frozen[:1], len(frozen), axis=0))
    # the diverged run's cost is inf, the campaign engine agrees on when it diverged
    mc = qc.montecarlo(model, ctrl, sc, n=2, rng=0, channels=["x", "y", "z"])
    np.testing.assert_allclose(mc.t_diverged, r.t_diverged)


def test_rolls_refuse_bad_numbers_before_running():
    model = qc.QuadrotorModel()
    sc = qc.Scenario.tilt(15, t_final=0.1)
    cl, B, Z0, K, P, PC, S, *_ = _prepare(model, qc.PID(), sc, None, None, None, None, "vm")
    roll = cl.traj_roll
    with pytest.raises(ValueError, match="z0 must have"):
        roll.run(Z0[:, :-1], [K, P, PC, S], 10)
    with pytest.raises(ValueError, match="constant input 1 must have shape"):
        roll.run(Z0, [K, P[:, :-1], PC, S], 10)
    with pytest.raises(ValueError, match="number of steps must be a positive int"):
        roll.run(Z0, [K, P, PC, S], 0)
    with pytest.raises(ValueError, match="4 constant inputs expected"):
        roll.run(Z0, [K, P], 10)
    with pytest.raises(ValueError, match="backend must be"):
        roll.run(Z0, [K, P, PC, S], 10, backend="gpu")
    with pytest.raises(ValueError, match="no running cost to bound"):
        cl.structure._special.clear()
        from quadctl.simulation.rolls import FoldRoll

        st = cl.structure.cost_step
        FoldRoll("qc_t", st.z, st.numbers, st.z_next, st.z_last, alive=st.alive).run(
            Z0[:, cl.cost_positions()], [K, P, PC, S], 5, stop_above=[1.0], backend="vm")


@needs_cc
def test_the_vm_rent_is_counted_across_processes(tmp_path, monkeypatch):
    """With ``backend="auto"`` a loop runs on the VM until its VM time has paid for its
    build (see :mod:`quadctl.simulation.rolls`).  That time is recorded in the compile
    cache, so a later process (here: a new roll of the same step) that finds the price
    already paid builds the library at once instead of paying again."""
    import casadi as ca

    from quadctl.simulation.rolls import _FLAGS, TrajRoll

    monkeypatch.setenv("QUADCTL_CACHE", str(tmp_path))
    z, c = ca.SX.sym("z", 2), ca.SX.sym("c", 1)

    def roll():
        return TrajRoll("rent_probe", z, [c], ca.vertcat(0.5 * z[0] + c, z[1] - z[0]),
                        z, ca.vertcat(z[0] * z[1]))

    first = roll()
    Z0, consts = np.array([[1.0, 2.0]]), [np.array([[0.25]])]
    Zv, Yv, engine = first.run(Z0, consts, 50)
    assert engine == "vm" and first._build is None      # far below the price: not built
    path = _compile.rent_file(*first._named_source(), _FLAGS)
    assert path.parent == tmp_path
    assert _compile.read_rent(path) == first._vm_seconds > 0   # what it paid is on record
    _compile.add_rent(path, first.price)                  # earlier runs paid the rest
    second = roll()
    second.run(Z0, consts, 50)
    assert second._build is not None                      # built on its first run
    assert second._build.result() is not None
    Zc, Yc, engine = second.run(Z0, consts, 50)
    assert engine == "c"
    np.testing.assert_array_equal(Zc, Zv)
    np.testing.assert_array_equal(Yc, Yv)
    # an unreadable record counts as nothing, and an unwritable cache records nothing
    path.write_text("not a number")
    assert _compile.read_rent(path) == 0.0
    (tmp_path / "a_file").write_text("")
    _compile.add_rent(tmp_path / "a_file" / "x.rent", 1.0)      # its folder is a file
    assert _compile.read_rent(tmp_path / "a_file" / "x.rent") == 0.0
