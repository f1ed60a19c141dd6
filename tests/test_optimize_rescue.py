"""The rescue start of :func:`spine_ref.analysis.optimize.optimize` (issue 20): where phase one found a
stable equilibrium but SLSQP stalls slightly outside the nonsmooth stability boundary from every
seeded start, a start from phase one's stable point with the constraint tightened lands inside.
The scenario is point 559 of the wide screening (docs/sensitivity_wide_morris_1000_results.csv):
no discs' stiffness, hypolordosis, a 100 N follower load — with the design point's exact floats
(these points sit where SLSQP's path is fragile: q = 80/3 rounded the other way, one ulp away,
sends every start elsewhere)."""
import numpy as np
import pytest

from spine_ref.analysis.optimize import optimize
from spine_ref.analysis.phase_one import phase_one
from spine_ref.model.readings import get_readings
from spine_ref.pipeline.scenario import Scenario
from spine_ref.pipeline.spine_main import build_problem, scenario_model

RD = get_readings("spec").with_(load_height_m=0.25, load_anterior_m=0.1, load_kind="follower",
                                load_anterior_from="body0_surface")
SC = Scenario(case="hypolordosis_32.1", q=26.666666666666664, b=4.0, Gp=13.333333333333332,
              Gd=0.0, load_N=100.00000000000001,
              disc_stiffness_scale=0.0, simulate=False, spread=False, readings=RD)


@pytest.fixture(scope="module")
def problem():
    return build_problem(scenario_model(SC), SC)[0]


def test_rescue_start_finds_a_feasible_optimum_the_seeded_starts_miss(problem):
    # two seeded starts (the thesis's five behave alike here: every one stalls infeasibly; two
    # keep the test at a quarter of the cost). With phase one's point the optimiser runs the same
    # seeded starts first (same draws, same solver: deterministic), then the rescue: starts 0, 1
    # of that run are what an optimisation without phase one gets, so they are not run twice.
    gate = phase_one(problem, n_starts=2, seed=0)
    assert gate.stable
    res = optimize(problem, n_starts=2, seed=0, phase_one=gate)
    seeded = res.starts[:2]
    assert [s.index for s in seeded] == [0, 1] and not any(s.feasible for s in seeded)
    assert res.success and res.best_start >= 2 and "rescue start" in res.reason
    # feasible for the ORIGINAL margin, checked here without the port's acceptance code
    a = res.alpha
    assert a.min() >= -1e-6 and a.max() <= 1 + 1e-6
    r = problem.Aeq @ a - problem.beq
    assert np.max(np.abs(r) / np.max(np.abs(problem.Aeq), axis=1)) <= 1e-6
    assert np.linalg.eigvals(problem.jacobian(a)).real.max() <= 0
    # and an optimisation from phase one's point: no more power than that point needs, and not
    # more than the seeded starts' stalled (infeasible) powers plus the tightening's small cost
    from spine_ref.physics.costfun import costfun
    assert res.power <= costfun(gate.alpha, problem.masses)[0]
    assert res.power <= min(s.power for s in seeded) * (1 + 1e-2)
