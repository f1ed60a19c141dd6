"""One scenario without simulation, today's code against the code of a fixed earlier commit, side
by side in one pytest-benchmark run (issue 10: "5× faster than today's code").

The baseline is ``BASELINE_COMMIT`` (main when the speed work started): its ``spine_ref`` package is
extracted with ``git archive`` into a temporary directory and imported as a second copy of the
package. Both copies are named ``spine_ref`` (the modules import each other absolutely and lazily),
so every call of the baseline runs inside :func:`_baseline_modules`, which swaps the baseline's
modules into ``sys.modules`` for the duration of the call and swaps today's back afterwards.

Run: ``PYTHONPATH=$PWD pytest tests/test_bench_scenario_speed.py --benchmark-enable
--benchmark-columns=min,median,rounds --benchmark-min-rounds=5``; ratio = baseline min / today min.
Figures: docs/performance.md, section "Speed (issue 10)".
"""
import contextlib
import importlib
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from spine_ref.pipeline.spine_main import Scenario, run_scenario

BASELINE_COMMIT = "6510a41c59b1be64201319623e969d0c4fbf31ac"
ROOT = Path(__file__).resolve().parents[1]
SC = Scenario(simulate=False)


def _own_modules():
    return {k: v for k, v in sys.modules.items() if k == "spine_ref" or k.startswith("spine_ref.")}


_BASE: dict = {}


@contextlib.contextmanager
def _baseline_modules():
    today = _own_modules()
    for k in today:
        del sys.modules[k]
    sys.modules.update(_BASE)
    try:
        yield
    finally:
        for k in list(_own_modules()):
            _BASE[k] = sys.modules.pop(k)      # keep lazily imported baseline modules
        sys.modules.update(today)


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs git and the repository to extract the baseline commit")
    dest = tmp_path_factory.mktemp("baseline")
    try:
        tar = subprocess.run(["git", "-C", str(ROOT), "archive", BASELINE_COMMIT, "spine_ref"],
                             check=True, capture_output=True).stdout
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"baseline commit not available: {exc.stderr.decode()[:200]}")
    subprocess.run(["tar", "-x", "-C", str(dest)], input=tar, check=True)
    with _baseline_modules():
        sys.path.insert(0, str(dest))
        try:
            # the baseline's own (flat) layout: spine_ref/spine_main.py (today's is
            # spine_ref/pipeline/spine_main.py since issue 27)
            sm = importlib.import_module("spine_ref.spine_main")
            assert Path(sm.__file__).is_relative_to(dest)
            old_run, old_scenario = sm.run_scenario, sm.Scenario
            first = old_run(old_scenario(simulate=False))   # also triggers the lazy imports
        finally:
            sys.path.remove(str(dest))

    def run():
        with _baseline_modules():
            return old_run(old_scenario(simulate=False))
    run.first_result = first
    return run


def _same_result(new, old):
    """Today's result is the baseline's optimum — as a member of the optimal set, not as bits
    (issue 20: the optimiser's path changed; the optimum is not unique, issue 7):

    * today's α* is a member of the optimal set whose power is the baseline's
      (spine_ref.analysis.optimality.membership: power to SAME_OPTIMUM_REL, bounds, equilibrium, stability,
      KKT), and so is the baseline's α* under today's problem;
    * τm as a function of α is unique: today's tdinvest at the baseline's α* gives the baseline's
      τm to 1e-10 relative (tdfind's brentq tolerance, relative ~1e-12 in τ = θ/ω, plus θ's
      round-off);
    * today's τm lies within the spread of τm over today's starts that reach the optimal power,
      together with the baseline's α* (tau_in_spread)."""
    from spine_ref.analysis.optimality import membership, tau_in_spread
    from spine_ref.studies.reproduce import optimum_spread
    from spine_ref.analysis.tdinvest import tdinvest
    assert new.verdict == old.verdict and new.status == old.status
    p = new.problem
    P_old = old.optimization.power
    m = membership(p, new.optimization.alpha, P_old, new.scenario.margin)
    assert m["ok"], (m["failed"], m["checks"])
    assert membership(p, old.optimization.alpha, new.optimization.power, new.scenario.margin)["ok"]
    a, b = tdinvest(*p.jacobian_parts(old.optimization.alpha)).tau_m, old.delay.tau_m
    assert (a == b) or (math.isfinite(a) and abs(a - b) <= 1e-10 * abs(b)), (a, b)
    sp = optimum_spread(new.optimization, p, None)
    assert tau_in_spread(new.delay.tau_m, list(sp["tau_m_s"]) + [b]), (new.delay.tau_m, sp)


@pytest.mark.benchmark(group="scenario without simulation: today vs baseline")
def test_bench_scenario_baseline(benchmark, baseline):
    res = benchmark.pedantic(baseline, rounds=5, iterations=1, warmup_rounds=0)
    assert res.status == "ok"


@pytest.mark.benchmark(group="scenario without simulation: today vs baseline")
def test_bench_scenario_today(benchmark, baseline):
    res = benchmark.pedantic(run_scenario, args=(SC,), rounds=5, iterations=1, warmup_rounds=1)
    _same_result(res, baseline.first_result)


@pytest.mark.benchmark(group="scenario without simulation: today vs baseline")
def test_bench_scenario_today_no_spread(benchmark, baseline):
    # spread off (Scenario.spread = False, the sweep configuration of
    # tools/sweeps/thesis_morris_1000.toml): the baseline's own work — the baseline commit predates
    # optimum_spread (issue 7) — so this is the like-for-like row; today's default (spread on)
    # does more work than the baseline. The best start's results are the same.
    sc = Scenario(simulate=False, spread=False)
    res = benchmark.pedantic(run_scenario, args=(sc,), rounds=5, iterations=1, warmup_rounds=1)
    _same_result(res, baseline.first_result)
    assert res.optimum_spread is None


@pytest.mark.benchmark(group="scenario without simulation: today vs baseline")
def test_bench_scenario_today_no_spread_sqp(benchmark, baseline):
    # the same work with the project's own SQP on DAQP (`--solver sqp`, issue 28) instead of
    # SLSQP: the same verified optimal set as the baseline's (membership both ways, τm within
    # the spread)
    sc = Scenario(simulate=False, spread=False, solver="sqp")
    res = benchmark.pedantic(run_scenario, args=(sc,), rounds=5, iterations=1, warmup_rounds=1)
    _same_result(res, baseline.first_result)
    assert res.optimization.method == "SQP"
