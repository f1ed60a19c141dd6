"""Time budgets of the verification tasks (issue 13; CPU time since issue 19): a task running past
its budget is an "error" result with the reason and where it stopped — never a hang; in the main
thread by the SIGPROF CPU-time timer (and a ten times looser SIGALRM wall-clock hang guard),
elsewhere by the cooperative deadline of the DDE solver on the thread's CPU clock. The verdict does
not depend on the machine's load: a task starved of CPU by competing processes keeps its verdict."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from verification_tasks.registry import (BUDGETS, DEFAULT_BUDGET_S, ERROR, PASS, Context, Task,
                                         all_tasks, check, evaluate, time_limit, wall_guard_s)

ROOT = Path(__file__).resolve().parent.parent


def _task(outputs_fn):
    t = Task("1.1", reference="test", kind="identity/property", outputs_fn=outputs_fn)
    t.checks_fn = lambda ctx, out: [check("x", 0.0, 1.0, "test")]
    return t


def test_every_task_has_a_budget():
    for t in all_tasks():
        assert t.budget_s == BUDGETS.get(t.id, DEFAULT_BUDGET_S) and t.budget_s >= 60.0


_RUNAWAY = """
import json, time
import spine_ref.analysis.dde  # noqa: F401  (imported before the clock starts)
from verification_tasks.registry import Context, Task, check, evaluate

def _spin(ctx):
    while True:            # a runaway Python loop, as in a solver that never converges
        sum(range(1000))

t = Task("1.1", reference="test", kind="identity/property", outputs_fn=_spin)
t.checks_fn = lambda ctx, out: [check("x", 0.0, 1.0, "test")]
t0 = time.monotonic()
r = evaluate(t, Context(), budget_s=0.3)
print(json.dumps({"status": r.status, "message": r.message, "cpu": r.cpu_seconds,
                  "wall": time.monotonic() - t0}))
"""


def test_runaway_task_is_an_error_within_its_budget():
    """Stopped at the budget by the CPU-time timer, not only by the hang guard, in a process of
    its own (no pytest-xdist I/O thread). The CPU the task got (process_time, exact) lies in
    [0.5, 1]·budget + 0.1 s: ITIMER_PROF counts whole scheduler ticks charged to whoever runs
    at the tick, so on a loaded machine it fires after less exact CPU than the budget (0.24 of
    0.3 s measured at load average 6, 0.29 quiet) but never after more than the budget plus the
    timer's delivery and evaluate's own work (≤ 0.1 s); a budget armed tenfold too loose (3 s)
    or tenfold too tight (0.03 s) fails."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", _RUNAWAY], cwd=ROOT, env=env, text=True,
                         capture_output=True, timeout=120)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["wall"] < wall_guard_s(0.3) + 2.0                   # the hang guard at the latest
    assert r["status"] == ERROR and "time budget" in r["message"] and "_spin" in r["message"], r
    assert "hang guard" not in r["message"] and 0.15 <= r["cpu"] <= 0.3 + 0.1, r


def _sleep(ctx):
    time.sleep(1.0)        # waits without computing: costs no CPU time
    return {}


def test_the_budget_is_cpu_time_not_wall_clock():
    """1 s of waiting is within a 0.5 s CPU budget (a wall-clock budget fails this)."""
    r = evaluate(_task(_sleep), Context(), budget_s=0.5)
    assert r.status == PASS, r.message
    assert r.seconds >= 1.0 and r.cpu_seconds < 0.5


def test_a_task_waiting_forever_is_stopped_by_the_wall_clock_guard():
    def wait(ctx):
        while True:
            time.sleep(0.05)
    t0 = time.monotonic()
    r = evaluate(_task(wait), Context(), budget_s=0.1)      # guard: 10 × 0.1 s = 1 s of wall time
    assert r.status == ERROR and "hang guard" in r.message and "wait" in r.message, r.message
    assert 0.9 <= time.monotonic() - t0 < 10.0


_LOADED = """
import json, os, sys, time
import spine_ref.analysis.dde  # noqa: F401  (imported before the clock starts: the task is the loop below)
from verification_tasks import registry
from verification_tasks.registry import Context, Task, check, evaluate

def burn(ctx):                      # a fixed amount of CPU work: 0.1 s of this process's CPU
    c0 = time.process_time()
    while time.process_time() - c0 < 0.1:
        sum(range(1000))
    return {}

t = Task("1.1", reference="test", kind="identity/property", outputs_fn=burn)
t.checks_fn = lambda ctx, out: [check("x", 0.0, 1.0, "test")]
registry.WALL_GUARD_FACTOR = 1000.0  # this test is about the CPU budget, not the hang guard
os.sched_setaffinity(0, {CPU})
os.nice(10)                         # below the competing busy loop's priority (CFS weight 110 vs 1024)
print("ready", flush=True)
sys.stdin.readline()                # the busy loops run from here on
r = evaluate(t, Context(), budget_s=BUDGET)
print(json.dumps({"status": r.status, "wall": r.seconds, "cpu": getattr(r, "cpu_seconds", None),
                  "message": r.message}))
"""


def test_same_verdict_under_a_competing_cpu_load():
    """A busy-loop process shares one core with the task, which runs at nice 10 (CFS weight 110
    against the loop's 1024): the task gets at most a tenth of the core, so its 0.1 s of CPU
    take ≈ 1 s of wall — beyond its 0.3 s budget, which a wall-clock budget would make an error —
    while its CPU time, and so its verdict, stay the same. (One loop at nice 0 against nice 10
    starves the task as much as three loops against nice 5, at a third of the CPU.)"""
    if not hasattr(os, "sched_setaffinity"):
        import pytest
        pytest.skip("needs os.sched_setaffinity (Linux)")
    cpu = min(os.sched_getaffinity(0))
    budget = 0.3
    spin = f"import os\nos.sched_setaffinity(0, {{{cpu}}})\nwhile True: pass\n"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    code = _LOADED.replace("CPU", str(cpu)).replace("BUDGET", str(budget))
    child = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env, text=True,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    spinners = []
    try:
        assert child.stdout.readline().strip() == "ready"      # imports done, pinned, niced
        spinners = [subprocess.Popen([sys.executable, "-c", spin])]
        time.sleep(0.3)                                         # the busy loop is running
        stdout, stderr = child.communicate("go\n", timeout=180)
    finally:
        for p in spinners + [child]:
            p.kill()
            p.wait()
    assert child.returncode == 0, stderr
    r = json.loads(stdout.strip().splitlines()[-1])
    assert r["status"] == PASS, r["message"]
    assert r["wall"] > budget, f"the load did not starve the task ({r}): the test proves nothing"
    assert r["cpu"] < budget


def test_enclosing_alarm_is_restored():
    """pytest-timeout's own SIGALRM timer must survive a task's budget."""
    fired = []
    old = signal.signal(signal.SIGALRM, lambda *a: fired.append(1))
    try:
        signal.setitimer(signal.ITIMER_REAL, 2.0)
        with time_limit(0.2):
            pass
        remaining = signal.getitimer(signal.ITIMER_REAL)[0]
        assert 1.0 < remaining <= 2.0
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def test_outside_main_thread_the_dde_solver_stops_at_the_deadline():
    from spine_ref.analysis.dde import solve_dde

    def runaway(ctx):      # τ = 1e−6 s over 100 s: ≥ 1e8 steps (of CPU time, on the thread's clock)
        return {"x": solve_dde(lambda t, x, xd: -xd, (0.0, 100.0), [1.0], 1e-6).y}

    box = {}
    th = threading.Thread(target=lambda: box.update(r=evaluate(_task(runaway), Context(),
                                                               budget_s=0.5)))
    t0 = time.monotonic()
    th.start()
    th.join(30.0)
    assert not th.is_alive() and time.monotonic() - t0 < 10.0
    assert box["r"].status == ERROR and "time budget" in box["r"].message, box["r"].message
    # and a finished solve is unchanged by an enclosing deadline
    from spine_ref.analysis.dde import deadline
    a = solve_dde(lambda t, x, xd: -xd, (0.0, 3.0), [1.0], 1.0).y
    with deadline(60.0):
        b = solve_dde(lambda t, x, xd: -xd, (0.0, 3.0), [1.0], 1.0).y
    assert np.array_equal(a, b)
