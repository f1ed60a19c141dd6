"""Benchmarks of the activation optimisation (SPEC §8) at the trunk's real size.

Synthetic, seeded problem (spine_ref.optimize.synthetic_problem): n = 90 muscles, 18 DOFs,
36×36 Jacobians of mechanical structure J = [[0, I], [K(α), C(α)]], 18 equilibrium rows,
unstable at α = 0 so the stability constraint binds. Goal: 5-start SLSQP < 3 s.

Run with ``pytest tests/test_bench_optimize.py --benchmark-enable``; in the normal run (benchmarks
disabled) each executes once and still checks its result. On a machine shared with other jobs,
set OPENBLAS_NUM_THREADS=1: the 36×36 / 90×90 BLAS calls gain nothing from threads and lose
up to 10× to thread contention (measured; see docs/optimisation.md).
"""
import numpy as np
import pytest

from spine_ref.nlcon import nlcon
from spine_ref.optimize import STATUS_OPTIMAL, optimize, synthetic_problem

pytestmark = [pytest.mark.task_12]

PROBLEM, ALPHA_TRUE = synthetic_problem(seed=0)
ALPHA = np.random.default_rng(1).uniform(0.0, 1.0, PROBLEM.n_muscles)


@pytest.mark.benchmark(group="optimisation")
def test_bench_optimize_5_starts(benchmark):
    res = benchmark.pedantic(optimize, args=(PROBLEM,), kwargs=dict(n_starts=5, seed=0),
                             rounds=3, iterations=1)
    assert res.status == STATUS_OPTIMAL, res.summary()
    assert sum(s.feasible for s in res.starts) >= 3
    # the stability constraint is active at the optimum (α = 0 and α_true are both unstable)
    assert res.max_real_eigenvalue > -res.margin - 1e-6


@pytest.mark.benchmark(group="J(alpha) assembly")
def test_bench_jacobian_assembly(benchmark):
    J = benchmark(PROBLEM.jacobian, ALPHA)
    assert J.shape == (36, 36)
    np.testing.assert_allclose(J, PROBLEM.J0 + np.tensordot(ALPHA, PROBLEM.Ja, axes=1),
                               rtol=0, atol=1e-12)


@pytest.mark.benchmark(group="nlcon")
def test_bench_nlcon(benchmark):
    c, G = benchmark(nlcon, ALPHA, PROBLEM)
    assert c.shape == (36,) and G.shape == (36, 90)
