"""quadctl's NMPC against an independent MPC toolbox: do-mpc.

do-mpc (Fiedler et al., "do-mpc: Towards FAIR nonlinear and robust model
predictive control", Control Engineering Practice 140, 2023; on the package
index, ``pip install ".[oracle]"``) builds its own NLP from a model, an
objective and bounds.  It is given the same optimal-control problem as
:class:`quadctl.NMPC`: a ``discrete`` model whose right-hand side is the
NMPC's RK4 map (do-mpc's default would be orthogonal collocation, another
discretisation with another optimum), the same stage and terminal costs
written here again from the weights (the reference of each node as a
time-varying parameter), the same rotor-speed bounds, horizon and initial
state.  Both optima, solved by IPOPT to tight tolerances, must agree: the
first input and the optimal cost to 1e-6.  A second case drives the rotors
to their limits, so the bounds are active at the optimum.

Without ``do_mpc`` installed the module is skipped, unless
``QUADCTL_REQUIRE_ORACLE=1`` (set by CI).
"""

import os

import numpy as np
import pytest

import casadi as ca
import quadctl as qc
from quadctl.controllers.mpc import NMPC, NMPCWeights, NX

if os.environ.get("QUADCTL_REQUIRE_ORACLE") == "1":
    import do_mpc
else:
    do_mpc = pytest.importorskip("do_mpc")

pytestmark = [pytest.mark.oracle,
              # do-mpc calls numpy on casadi values (casadi notes it once)
              pytest.mark.filterwarnings("ignore:(?s).*numpy function was called:FutureWarning")]

HORIZON = 20


def _dompc_solve(nmpc, model, x0, Y):
    """The NMPC's OCP set up and solved with do-mpc (see the module docstring):
    the first wrench and the optimal cost."""
    return _dompc_setup(nmpc, model, x0, Y)()


def _dompc_setup(nmpc, model, x0, Y):
    """do-mpc's controller of the NMPC's OCP, set up; returns ``solve()``: one
    ``make_step`` from the initial guess (the part ``benchmarks/bench_mpc.py`` times),
    then the first wrench and the optimal cost."""
    p = model.params
    pv = p.to_vector()
    F = nmpc.discrete_dynamics(model)
    dm = do_mpc.model.Model("discrete", "SX")
    x = dm.set_variable("_x", "x", shape=(NX, 1))
    v = dm.set_variable("_u", "v", shape=(4, 1))
    yref = dm.set_variable("_tvp", "yref", shape=(NX, 1))
    dm.set_rhs("x", F(x, v, pv))
    dm.setup()

    g = nmpc.gains
    q = ca.DM(g.state_weights())
    r = ca.DM(g.input_weights())
    w2h = p.mass * p.g / (4 * p.Kf)
    M = qc.QuadrotorModel(p).mixer                         # U = M Omega^2
    U = M(w2h * v, pv)
    du = U - ca.DM([p.mass * p.g, 0, 0, 0])
    e = x - yref
    mpc = do_mpc.controller.MPC(dm)
    mpc.settings.n_horizon = nmpc.horizon
    mpc.settings.t_step = nmpc.period
    mpc.settings.store_full_solution = True
    mpc.settings.nlpsol_opts = {"ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-10,
                                "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}
    mpc.set_objective(lterm=ca.dot(q * e, e) + ca.dot(r * du, du),
                      mterm=g.terminal * ca.dot(q * e, e))
    mpc.set_rterm(v=0.0)
    tvp = mpc.get_tvp_template()
    for k in range(nmpc.horizon + 1):
        tvp["_tvp", k, "yref"] = Y[:, k]
    mpc.set_tvp_fun(lambda t: tvp)
    mpc.bounds["lower", "_u", "v"] = np.full(4, p.omega_min**2 / w2h)
    mpc.bounds["upper", "_u", "v"] = np.full(4, p.omega_max**2 / w2h)
    mpc.setup()
    J = ca.Function("J", [mpc._opt_x, mpc._opt_p], [mpc._nlp_obj])

    def solve(step=None):
        mpc.x0 = x0
        mpc.set_initial_guess()
        v0 = np.asarray((step or mpc.make_step)(x0)).ravel()
        assert mpc.solver_stats["success"], mpc.solver_stats["return_status"]
        cost = float(J(mpc.opt_x_num, mpc.opt_p_num))
        return np.asarray(M(w2h * v0, pv)).ravel(), cost

    solve.controller = mpc
    return solve


def _case(name):
    m = qc.QuadrotorModel()
    nmpc = NMPC(horizon=HORIZON, rate=50)
    if name == "figure-eight":
        tr = qc.figure_eight()
        Y = nmpc.trajectory_reference(tr, 3.0)
        x0 = Y[:, 0].copy()
        x0[[0, 2, 9, 11]] += [0.05, -0.04, 0.2, -0.1]        # off the reference, tilted
    else:                                                   # a 3 m climb and 2 m sideways
        nmpc = nmpc.with_gains(NMPCWeights(q_z=400.0, q_xy=200.0))
        x0 = m.hover_state(z=1.0)[:NX]
        Y = nmpc.hold_reference(x0)
        Y[6] += 3.0
        Y[8] += 2.0
    return m, nmpc, x0, Y


@pytest.mark.parametrize("name", ["figure-eight", "saturating"])
def test_same_optimum_as_dompc(name):
    m, nmpc, x0, Y = _case(name)
    ours = nmpc.solve(m, x0, Y)
    assert ours.success
    u_do, cost_do = _dompc_solve(nmpc, m, x0, Y)
    np.testing.assert_allclose(ours.u, u_do, atol=1e-6, rtol=0)
    assert abs(ours.cost - cost_do) <= 1e-6 * max(1.0, abs(cost_do))
    if name == "saturating":   # the rotor limits bind at the optimum
        hi = m.params.omega_max**2 / (m.params.mass * m.params.g / (4 * m.params.Kf))
        assert ours.V.max() > hi - 1e-6
    # (the time ratio to do-mpc is benchmarks/bench_mpc.py's row (b))
