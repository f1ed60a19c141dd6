"""Issue 20's speed targets, measured side by side, into docs/performance.md (between
``<!-- generated:issue20:start/end -->``):

* one pytest-benchmark run of tests/test_bench_scenario_speed.py (one scenario without
  simulation: today, spread off — the baseline's work — against the baseline commit 6510a41,
  extracted with git archive) and tests/test_bench_issue20.py (a feasible and an infeasible
  scenario; the direct critical-stiffness search of Table 5-2's normal case);
* with ``--reproduce``: ``spine-ref reproduce --readings thesis`` from a cold cache (a fresh
  temporary folder, ``--no-cache``), its CPU time (user + system of the process and its worker
  processes, from ``resource.getrusage(RUSAGE_CHILDREN)``) and reproduction.json's ``compute_s``
  (the sum of each computation's wall time).

Usage: ``PYTHONPATH=$PWD nice -n 10 python tools/bench_issue20.py [--reproduce] [--print]``.
"""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
from bench_fast_rhs import _uptime  # noqa: E402
from bench_issue10 import run_benchmarks, write_generated  # noqa: E402

DOC = ROOT / "docs" / "performance.md"
START, END = "<!-- generated:issue20:start -->", "<!-- generated:issue20:end -->"
TARGETS = ["tests/test_bench_scenario_speed.py::test_bench_scenario_baseline",
           "tests/test_bench_scenario_speed.py::test_bench_scenario_today_no_spread",
           "tests/test_bench_scenario_speed.py::test_bench_scenario_today_no_spread_sqp",
           "tests/test_bench_issue20.py"]
#: the issue's figure for today's reproduce --readings thesis, cold cache (CPU s, 2 workers)
BEFORE_REPRODUCE_CPU_S = 469.0


def fmt(v):
    return f"{v * 1e3:.0f} ms" if v < 1 else f"{v:.2f} s"


def reproduce_cold() -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "repro"
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        before = _uptime()
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "spine_ref.cli", "reproduce", "--readings",
                            "thesis", "--out", str(out), "--no-cache"], cwd=ROOT, env=env,
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        after = _uptime()
        if r.returncode != 0:
            sys.exit(f"reproduce failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
        doc = json.loads((out / "reproduction.json").read_text())
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"cpu_s": cpu, "wall_s": wall, "compute_s": doc["compute_s"],
            "summary": doc["summary"], "before": before, "after": after}


def breakdown(rounds: int = 5, solver: str = "slsqp") -> dict:
    """Where one scenario's time goes (today, spread off, the benchmark's scenario, with
    ``solver``): the minimum over ``rounds`` runs of run_scenario's own timings (Jacobian pieces,
    optimisation with phase one, delay margin, total), of phase one alone (a timing wrapper
    around run_scenario's ``phase_one``), and of the time inside the compiled QP cores: SLSQP's
    ``_slsqplib.slsqp`` (the LSQ subproblem of every iteration and line-search step; phase one
    and, with solver "slsqp", the 5 starts) by a timing wrapper, and with solver "sqp" DAQP's own
    time per start (``StartResult.qp_time_s``, measured by sqp.py around ``daqp.solve``)."""
    import scipy.optimize._slsqp_py as sp

    import spine_ref.pipeline.spine_main as sm
    from spine_ref.pipeline.scenario import Scenario
    sc = Scenario(simulate=False, spread=False, solver=solver)
    core, p1 = sp.slsqp, sm.phase_one
    acc = {"t": 0.0, "n": 0, "p1": 0.0, "p1_slsqp": 0.0}

    def timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return core(*a, **k)
        finally:
            acc["t"] += time.perf_counter() - t0
            acc["n"] += 1

    def timed_p1(*a, **k):
        t0, s0 = time.perf_counter(), acc["t"]
        try:
            return p1(*a, **k)
        finally:
            acc["p1"] += time.perf_counter() - t0
            acc["p1_slsqp"] += acc["t"] - s0
    sm.run_scenario(sc)
    best: dict = {}
    sp.slsqp, sm.phase_one = timed, timed_p1
    try:
        for _ in range(rounds):
            acc.update(t=0.0, n=0, p1=0.0, p1_slsqp=0.0)
            res = sm.run_scenario(sc)
            tm = res.timings
            starts = res.optimization.starts
            qp = sum(s.qp_time_s for s in starts) if solver == "sqp" else acc["t"] - acc["p1_slsqp"]
            part = {"total": tm["total"], "jacobian_pieces": tm["jacobian pieces"],
                    "optimisation": tm["optimisation"], "delay_margin": tm["delay margin"],
                    "phase_one": acc["p1"], "phase_one_slsqp": acc["p1_slsqp"],
                    "starts": tm["optimisation"] - acc["p1"], "starts_qp": qp,
                    "slsqp_core": acc["t"], "slsqp_calls": acc["n"],
                    "iterations": sum(s.iterations for s in starts)}
            for k, v in part.items():
                best[k] = min(best.get(k, v), v)
    finally:
        sp.slsqp, sm.phase_one = core, p1
    return best


def parts_line(parts: dict, solver: str, b5: float) -> str:
    """One sentence of the measured breakdown of one solver's scenario."""
    qp_name = ("SLSQP's own core (`_slsqplib.slsqp`)" if solver == "slsqp"
               else "DAQP's own time (the QP subproblems)")
    tot = parts["total"]
    other = tot - parts["jacobian_pieces"] - parts["optimisation"] - parts["delay_margin"]
    return (f"`--solver {solver}`: total {fmt(parts['total'])}; Jacobian pieces "
            f"{fmt(parts['jacobian_pieces'])}; phase one {fmt(parts['phase_one'])} (of which "
            f"SLSQP's core {fmt(parts['phase_one_slsqp'])}); the 5 starts "
            f"{fmt(parts['starts'])} ({parts['iterations']} iterations), of which {qp_name} "
            f"{fmt(parts['starts_qp'])} — {parts['starts_qp'] / parts['starts']:.0%} of the "
            f"starts, the rest the objective and the spectral constraint's evaluations "
            f"(eigen-decompositions of J(α) and their sensitivities) and the solver's own Python; "
            f"delay margin (`tdinvest`) {fmt(parts['delay_margin'])}; the rest of run_scenario "
            f"(model, joint loads, result) {fmt(other)}. Shares of the total: the starts "
            f"{parts['starts'] / tot:.0%}, their QP solver {parts['starts_qp'] / tot:.0%}, phase "
            f"one {parts['phase_one'] / tot:.0%}, the delay margin "
            f"{parts['delay_margin'] / tot:.0%}, the Jacobian pieces "
            f"{parts['jacobian_pieces'] / tot:.0%}.")


def table(st, before, after, data, rep, parts=None) -> str:
    mi = {k: v["min"] for k, v in st.items()}
    me = {k: v["median"] for k, v in st.items()}
    ro = {k: v["rounds"] for k, v in st.items()}
    base, today = "test_bench_scenario_baseline", "test_bench_scenario_today_no_spread"
    sqp = "test_bench_scenario_today_no_spread_sqp"
    feas, inf, qc = ("test_bench_feasible_scenario", "test_bench_infeasible_scenario",
                     "test_bench_qcrit_table_5_2_normal")
    r1 = mi[base] / mi[today]
    r2 = mi[inf] / mi[feas]
    # the same work measured twice in the run (today's SLSQP row and the feasible row, both
    # Scenario(simulate=False, spread=False)): their ratio is how far the load moved between
    # rows, and every ratio of rows carries that factor
    drift = max(mi[today], mi[feas]) / min(mi[today], mi[feas])

    def met(ratio, goal, at_least):
        verdict = "yes" if (ratio >= goal if at_least else ratio <= goal) else "**no**"
        if drift > 1 and goal / drift <= ratio <= goal * drift:
            verdict += " (within the run's load drift)"
        return verdict
    rows = [
        ("one scenario without simulation, today (spread off: the baseline's work — Jacobians, "
         "5-start optimisation, delay margin)", today, f"{r1:.2f}× faster than the baseline",
         "≥ 5× faster", met(r1, 5, True)),
        ("the same with `--solver sqp` (the project's SQP on DAQP, issue 28)", sqp,
         f"{mi[base] / mi[sqp]:.2f}× faster than the baseline", "≥ 5× faster",
         met(mi[base] / mi[sqp], 5, True)),
        ("the same, baseline commit 6510a41", base, "1", "", ""),
        ("a feasible scenario (thesis, spread off)", feas, "1", "", ""),
        ("an infeasible scenario (discs off, q = 5: no stable equilibrium)", inf,
         f"{r2:.2f}× the feasible one", "≤ 3×", met(r2, 3, False)),
        ("critical stiffness of Table 5-2's normal case (`thesis`, Ji), direct: phase one per "
         "probe", qc, "", "", ""),
    ]
    mach = data["machine_info"]
    lines = [f"Command: `python tools/bench_issue20.py{' --reproduce' if rep else ''}` — one "
             f"pytest-benchmark run of {', '.join('`' + x + '`' for x in TARGETS)}; OpenBLAS "
             f"1 thread. Machine: {mach.get('cpu', {}).get('brand_raw', mach.get('processor'))},"
             f" {os.cpu_count()} cores, Python {mach['python_version']}; "
             f"{data['datetime'][:16].replace('T', ' ')} UTC.",
             f"Load: `{before}` before, `{after}` after. The same work measured twice (today's "
             f"row and the feasible scenario's) is {drift:.2f}× apart in this run: the load moved "
             f"between rows by that factor, and a ratio of rows within it of its goal is marked "
             f"so.", "",
             "| what | min | median | rounds | ratio (min / min) | goal | met? |",
             "|---|---|---|---|---|---|---|"]
    for label, k, ratio, goal, met in rows:
        lines.append(f"| {label} | {fmt(mi[k])} | {fmt(me[k])} | {ro[k]} | {ratio} | {goal} | "
                     f"{met} |")
    wide = ROOT / "docs" / "sensitivity_wide_morris_1000_run.json"
    if wide.exists():
        w = json.loads(wide.read_text())
        ok = w["complete"] and w["wall_s"] <= 1800
        lines += ["", f"The 1 000-scenario Morris screening over wide ranges (docs/sensitivity.md, "
                  f"\"The wide screening\"; its own timing record `{wide.relative_to(ROOT)}`, "
                  f"written by `python tools/sensitivity_showcase.py --spec {w['name']}`): "
                  f"{w['points']} design points, {w['computed_now']} computed, **{w['wall_s']:.0f} s "
                  f"wall** on {w.get('workers') or 2} local Dask workers (goal < 30 min: "
                  f"{'met' if ok else '**not met**'}); load {w['load']}."]
    if parts:
        b5 = mi[base] / 5
        lines += ["", "Where today's scenario spends its time (run_scenario's own timings, timing "
                  "wrappers around phase one and SLSQP's core, DAQP's time as sqp.py measures it; "
                  "minimum of 5 runs each, same process after the benchmarks). A 5× speed-up "
                  f"needs the whole scenario in {fmt(b5)} (the baseline's min / 5, from the "
                  "rows above). The breakdown is measured after the rows, at the load of that "
                  "moment, so its parts are compared with its own total (shares), not with that "
                  "budget; the solvers' lines are measured back to back."]
        for solver, pt in parts.items():
            lines += ["", "* " + parts_line(pt, solver, b5)]
    if rep:
        ok = rep["cpu_s"] <= 90
        lines += ["", f"`spine-ref reproduce --readings thesis --no-cache` (2 workers), cold "
                  f"cache: **{rep['cpu_s']:.0f} s of CPU** (process + workers; goal ≤ 90 s: "
                  f"{'met' if ok else '**not met**'}; the issue's figure before: "
                  f"{BEFORE_REPRODUCE_CPU_S:.0f} s), {rep['wall_s']:.0f} s wall; "
                  f"reproduction.json's compute_s (the sum of each computation's wall time, "
                  f"inflated by the load) {rep['compute_s']:.0f} s; {rep['summary']}.",
                  f"Load: `{rep['before']}` before, `{rep['after']}` after."]
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    st, before, after, data = run_benchmarks(TARGETS)
    parts = {solver: breakdown(solver=solver) for solver in ("slsqp", "sqp")}
    rep = reproduce_cold() if "--reproduce" in argv else None
    text = table(st, before, after, data, rep, parts)
    print(text)
    if "--print" in argv:
        return 0
    write_generated(DOC, START, END, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
