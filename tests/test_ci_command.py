"""The README's test command is the one CI runs and the one tools/readme_numbers.py times: the
three spell it the same (a README saying `-n 2` while CI ran serially — or the reverse — would
make the README's test time a claim about another command)."""
import re
from pathlib import Path

from tools.readme_numbers import TEST_COMMAND

ROOT = Path(__file__).resolve().parent.parent


def _command_after_install(text: str) -> str:
    m = re.search(r'editable_mode=compat && python -m (pytest[^#\n]*)', text)
    assert m, "no `pip install -e ... && python -m pytest ...` line"
    return " ".join(m.group(1).split())


def test_readme_ci_and_the_timer_run_the_same_test_command():
    readme = _command_after_install((ROOT / "README.md").read_text(encoding="utf-8"))
    ci = _command_after_install((ROOT / ".ci" / "run").read_text(encoding="utf-8"))
    assert readme == ci == " ".join(TEST_COMMAND)


def test_the_comparison_sees_a_different_command():
    """The extraction is not blind: a README line without -n 2 gives another command."""
    line = 'pip install -e ".[test]" --config-settings editable_mode=compat && python -m pytest -q  # x'
    assert _command_after_install(line) == "pytest -q" != " ".join(TEST_COMMAND)


def test_the_benchmark_command_is_not_disabled_by_the_parallel_run():
    """The README's benchmark command (`pytest tests/test_bench_*.py --benchmark-enable`) next to
    pytest-xdist: with `--dist` in addopts pytest-benchmark disabled itself with a warning, which
    filterwarnings = error turned into an INTERNALERROR (every benchmark lost). One cheap
    benchmark file, collected and run as the README says."""
    import os
    import subprocess
    import sys
    # as a user's shell would start it: not as an xdist worker (the README's -n 2 run sets
    # PYTEST_XDIST_* in this process's environment, which pytest-benchmark reads as parallel)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_XDIST")}
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "tests/test_bench_kinematics.py", "--benchmark-enable",
                        "--benchmark-disable-gc", "--benchmark-min-rounds=1",
                        "--benchmark-max-time=0.01", "--benchmark-warmup=off"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "INTERNALERROR" not in r.stdout + r.stderr, r.stdout[-2000:]
    assert "benchmark" in r.stdout.lower()          # the benchmark table was printed


def test_readme_numbers_writes_no_test_time_for_a_failing_run():
    """tools/readme_numbers.py --tests wrote the time of a run with a failing test as the suite's;
    a failing run (any non-zero exit) now leaves the README's test time alone."""
    from tools.readme_numbers import suite_time_line
    line = suite_time_line(0, 290.0, 0.8)
    assert line.startswith("about 4.8 minutes (`python -m pytest -q -n 2 --dist loadfile`)")
    assert "load average 0.8" in line
    assert suite_time_line(1, 290.0, 0.8) is None and suite_time_line(2, 1.0, 0.0) is None
