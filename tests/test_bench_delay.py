"""Benchmarks (pytest-benchmark) of the delay analysis and the DDE solver.

The project runs pytest with ``--benchmark-disable`` (pyproject addopts): each benchmark then runs
once as an ordinary test (its assertions still apply). Time them with
``pytest tests/test_bench_delay.py --benchmark-enable``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from spine_ref.analysis.dde import solve_dde
from spine_ref.analysis.tdinvest import STATUS_MARGIN, tdinvest
from verification_tasks.references.linear_dde_exact import trunk_like_delay_system

pytestmark = [pytest.mark.task_15, pytest.mark.benchmark]


@pytest.fixture(scope="module")
def system():
    return trunk_like_delay_system()   # 36×36, rank Jd = 8, seeded


@pytest.mark.parametrize("method,n_grid", [("reduced", 4000), ("generalized", 1000)])
def test_bench_tdinvest_36(benchmark, system, method, n_grid):
    Ji, Jd = system
    res = benchmark(tdinvest, Ji, Jd, n_grid=n_grid, method=method)
    assert res.status == STATUS_MARGIN and res.tau_m == pytest.approx(0.0792924, rel=1e-5)


@pytest.mark.task_16
@pytest.mark.parametrize("factor", [0.99])
def test_bench_simulation_36_5s(benchmark, system, factor):
    """5 s of the 36-state linear DDE at 0.99·τm after a 0.01° disturbance (docs/model.md §10 setting),
    dde23 default tolerances."""
    Ji, Jd = system
    tau = factor * 0.0792924
    x0 = np.zeros(36)
    x0[0] = math.radians(0.01)

    def run():
        return solve_dde(lambda t, x, xd: Ji @ x + Jd @ xd, (0.0, 5.0), np.zeros(36), tau, y0=x0)

    r = benchmark(run)
    assert r.status == "ok" and r.t[-1] == 5.0


@pytest.fixture(scope="module")
def trunk():
    """The thesis trunk at its optimum (normal lordosis, 200 N, 5 starts, seed 0)."""
    from spine_ref.model.model import build_model
    from spine_ref.model.model_parameters import lordosis_case
    from spine_ref.analysis.optimize import optimize
    from spine_ref.pipeline.spine_main import Scenario, build_problem

    model = build_model(lordosis_case("normal_58.1"), load_N=200.0)
    problem, _ = build_problem(model, Scenario())
    opt = optimize(problem, n_starts=5, seed=0)
    Ji, Jd = problem.jacobian_parts(opt.alpha)
    return model, opt, Ji, Jd


@pytest.mark.parametrize("certify,prescreen", [(True, True), (True, False), (False, False)],
                         ids=["prescreened", "certified", "eigvals"])
def test_bench_tdinvest_trunk(benchmark, trunk, certify, prescreen):
    """Delay margin of the trunk's (Ji, Jd) (‖Ji‖ ≈ 2e6, quasi-static crossing at 1.5e-3 rad/s):
    the modal pre-screen before the Gershgorin-certified sweep (default, issue 28), the certified
    sweep alone (issue 10) and eigenvalues at every swept point — side by side in one run."""
    _, _, Ji, Jd = trunk
    benchmark.group = "tdinvest trunk"
    res = benchmark(tdinvest, Ji, Jd, certify=certify, prescreen=prescreen)
    # What is unique is τm *of this machine's (Ji, Jd)*, not a number: the optimum α is not
    # unique (the margin constraint is active, the power flat along it), so τm moved from
    # 0.2652283 s (docs/delay_analysis.md) to 0.26522868 s with numpy 2.4/scipy 1.17 (issue 29,
    # item 4). The independent check: the pseudospectral rightmost root crosses the axis at τm.
    assert res.status == STATUS_MARGIN and abs(res.tau_m - 0.2652283) < 1e-3   # the same optimum
    assert _crossing_bracketed(Ji, Jd, res.tau_m)


#: relative bracket around τm for the pseudospectral check. The rightmost root moves as
#: Re s ≈ 1.06·δ 1/s at τm·(1 + δ) (measured: ±1.0586e-5 at δ = ±1e-5, ±1.0586e-4 at ±1e-4),
#: so at δ = 1e-6 Re s ≈ ±1e-6 1/s, seven orders above the Newton-polished root's accuracy
#: (residual 1e-13); a τm off by 3e-6 relative puts both sides on one side of the axis.
TAU_BRACKET = 1e-6


def _crossing_bracketed(Ji, Jd, tau_m, delta=TAU_BRACKET) -> bool:
    from verification_tasks.references.pseudospectral import rightmost_roots
    below = rightmost_roots(Ji, Jd, tau_m * (1 - delta), N=12, k=4, refine=True)[0].real
    above = rightmost_roots(Ji, Jd, tau_m * (1 + delta), N=12, k=4, refine=True)[0].real
    return below < 0.0 < above


def test_the_crossing_check_fails_a_near_miss(trunk):
    """The check of the benchmark above can fail: τm 3·TAU_BRACKET too high (or too low) is
    rejected; the value of tdinvest on the same matrices passes."""
    _, _, Ji, Jd = trunk
    tau = tdinvest(Ji, Jd).tau_m
    assert _crossing_bracketed(Ji, Jd, tau)
    assert not _crossing_bracketed(Ji, Jd, tau * (1 + 3 * TAU_BRACKET))
    assert not _crossing_bracketed(Ji, Jd, tau * (1 - 3 * TAU_BRACKET))


@pytest.mark.task_16
@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_bench_spinedyn_trunk_5s(benchmark, trunk, kernel):
    """5 s nonlinear trunk simulation at 0.99·τm (Radau, jac = Ji, dde23 tolerances), with the
    right-hand side on the numpy path or the compiled kernel (spine_ref.physics.fast_rhs; compiled or
    loaded from the cache before timing)."""
    from spine_ref.pipeline.spine_main import Scenario
    from spine_ref.pipeline.spinedyn import reflex_rhs, spinedyn

    model, opt, Ji, Jd = trunk
    tau = 0.99 * 0.2652283
    sc = Scenario(t_end=5.0)
    f = reflex_rhs(model, opt.alpha, sc, kernel=kernel)
    f(0.0, np.zeros(36), np.zeros(36))
    benchmark.group = "spinedyn trunk 5 s"
    r = benchmark.pedantic(spinedyn, (model, opt.alpha, sc, tau), {"Ji": Ji, "kernel": kernel},
                           rounds=3, iterations=1)
    assert r.status == "ok" and r.trend.verdict == "approaching equilibrium"
