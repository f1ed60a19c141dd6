"""Benchmarks (pytest-benchmark) of the delay analysis and the DDE solver.

The project runs pytest with ``--benchmark-disable`` (pyproject addopts): each benchmark then runs
once as an ordinary test (its assertions still apply). Time them with
``pytest tests/test_bench_delay.py --benchmark-enable``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from spine_ref.dde import solve_dde
from spine_ref.tdinvest import STATUS_MARGIN, tdinvest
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
    """5 s of the 36-state linear DDE at 0.99·τm after a 0.01° disturbance (SPEC §10 setting),
    dde23 default tolerances."""
    Ji, Jd = system
    tau = factor * 0.0792924
    x0 = np.zeros(36)
    x0[0] = math.radians(0.01)

    def run():
        return solve_dde(lambda t, x, xd: Ji @ x + Jd @ xd, (0.0, 5.0), np.zeros(36), tau, y0=x0)

    r = benchmark(run)
    assert r.status == "ok" and r.t[-1] == 5.0
