"""Pytest configuration: one marker per verification group (``task_<g>``) and per task
(``task_<g>_<n>``), registered from the thesis's task table so ``pytest -m task_9`` runs group 9
and ``--strict-markers`` catches a typo."""
import csv
import os
import sys
from pathlib import Path

# Bytecode is cached for the test run even where the environment says PYTHONDONTWRITEBYTECODE=1
# (this machine and its CI do): otherwise each xdist worker re-compiles and assertion-rewrites
# every test module (≈ 8 s of CPU per worker) and each of the ≈ 40 child interpreters the tests
# start compiles spine_ref and verification_tasks from source (≈ 0.7 s each) — about 45 s of the
# README command's CPU. The .pyc files go to __pycache__ next to the sources (git-ignored; numba's
# cache is there already); validated by the source's mtime and size, so never stale. Only the
# test session and its children are affected, not a user's own runs.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

from hypothesis import settings  # noqa: E402

# CI runs the property tests derandomised (the same examples every run), so a green CI is
# reproducible; locally hypothesis explores new examples each run.
settings.register_profile("ci", derandomize=True, deadline=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

_TASKS = (Path(__file__).resolve().parent.parent / "verification_tasks" / "references" / "published"
          / "verification_tasks.csv")


def _task_ids():
    with _TASKS.open(newline="", encoding="utf-8") as fh:
        return [row["task"] for row in csv.DictReader(fh)]


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long-running test (simulation, optimisation)")
    for g in range(1, 17):
        config.addinivalue_line("markers", f"task_{g}: verification group {g}")
    for tid in _task_ids():
        config.addinivalue_line("markers", f"task_{tid.replace('.', '_')}: verification task {tid}")


import pytest  # noqa: E402


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Benchmarks (tests/test_bench_*.py) measure speed, they are not tests of correctness (every
    function they time is checked by a test of its own): with benchmarks disabled (the default,
    ``--benchmark-disable`` in addopts) they count as slow runs and the default ``-m 'not slow'``
    leaves them out; ``--benchmark-enable`` runs them."""
    if config.getoption("benchmark_enable", default=False):
        return
    for item in items:
        if item.path.name.startswith("test_bench_"):
            item.add_marker(pytest.mark.slow)
