"""The cost per scenario behind docs/sensitivity.md's Sobol section (issue 28), measured in one
process at nice 10 on the machine as it is: (1) the first points of the wide Morris screening's
design run again with today's code, against the CPU time its run recorded
(docs/sensitivity_wide_morris_1000_results.csv) — how much of the Sobol run's higher cost per
scenario is today's code or today's machine load rather than the design; (2) the first base
sample of the Sobol design (its 14 rows) with the SLSQP optimiser (the default) and with the
project's SQP (``solver = "sqp"``, spine_ref.analysis.sqp), side by side: the CPU ratio and
whether verdicts and powers agree; (3) what those scenarios are made of, counted under cProfile
while (2) runs: how many eigen-decompositions of the 36 × 36 state matrix each solver's scenarios
need (LAPACK's geev through scipy.linalg.eig/eigvals and numpy.linalg.eig/eigvals: phase one,
the power starts, the acceptance tests, the delay margin) and how many calls of SLSQP's compiled
core or of the SQP's QP solver, with the CPU each took, and the CPU time of one decomposition measured alone (the thesis
scenario's state matrix, best of 5 rounds of 200, no profiler) — the floor the decompositions set
on a scenario's cost whatever the optimiser. Writes docs/sensitivity_wide_sobol_cost_probe.json,
which tools/sensitivity_showcase.py's Sobol text reads.

The first base sample is the same for every N (the Sobol designs are nested), so the record of a
run with ``--sobol-spec wide_sobol_16`` holds for every N (wide_sobol_64, wide_sobol_1024_first, …).

    nice -n 10 python tools/sobol_cost_probe.py [--morris 6] [--sobol-spec wide_sobol_16]
"""
from __future__ import annotations

import argparse
import cProfile
import csv
import json
import os
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
OUT = ROOT / "docs" / "sensitivity_wide_sobol_cost_probe.json"
#: what (3) counts, by the profiler's (file, function) name: the eigen-solver calls, each reaching
#: LAPACK's geev once — scipy.linalg.eig (scipy.linalg.eigvals calls it, so it is not counted
#: again) and numpy.linalg.eig/eigvals; measured on this design's points, all but about one in
#: ten are the 36 × 36 state matrix's (the rest the delay margin's) — and each solver's inner solve
EIG_FUNCTIONS = (("_decomp.py", "eig"), ("_linalg.py", "eigvals"), ("_linalg.py", "eig"))
INNER = {"slsqp": ("~", "<built-in method scipy.optimize._slsqplib.slsqp>"),
         "sqp": ("sqp.py", "solve_step_qp")}


def profile_counts(stats: pstats.Stats, solver: str) -> dict:
    """Calls and CPU (cumulative, s) of the eigen-decompositions and of ``solver``'s inner solve
    in ``stats`` (EIG_FUNCTIONS: no decomposition is counted twice)."""
    def pick(keys):
        got = [(v[1], v[3]) for (f, _, fn), v in stats.stats.items()
               if any(f.endswith(a) and fn == b for a, b in keys)]
        return {"calls": sum(c for c, _ in got), "cpu_s": sum(t for _, t in got)}
    f, fn = INNER[solver]
    return {"eig": pick(EIG_FUNCTIONS), "inner": pick([(f, fn)]),
            "total_cpu_s": stats.total_tt}


def eig_time_s() -> float:
    """CPU time of one eigen-decomposition of the thesis scenario's 36 × 36 state matrix at its
    optimum's neighbourhood (the equilibrium LP point), alone: best of 5 rounds of 200 calls."""
    import numpy as np
    import scipy.linalg as sl
    from spine_ref.analysis.optimize import check_equilibrium
    from spine_ref.pipeline.spine_main import Scenario, build_problem, scenario_model
    sc = Scenario()
    problem, _ = build_problem(scenario_model(sc), sc)
    a = np.clip(check_equilibrium(problem, 1e-6)["alpha"], 0.0, 1.0)
    J = problem.jacobian(a)
    best = float("inf")
    for _ in range(5):
        t = time.thread_time()
        for _ in range(200):
            sl.eig(J)
        best = min(best, (time.thread_time() - t) / 200)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--morris", type=int, default=6, help="Morris design points to re-time")
    ap.add_argument("--sobol-spec", default="wide_sobol_16")
    args = ap.parse_args(argv)
    from spine_ref.base.files import atomic_write
    from spine_ref.studies.sweep import (SCENARIO, design_matrix, evaluate_scenario, load_spec,
                                         point_definition)
    from spine_ref.studies.sweepstore import code_version

    load = [os.getloadavg()[0]]
    sp = load_spec(ROOT / "tools" / "sweeps" / "wide_morris_1000.toml")
    X = design_matrix(sp)
    with open(ROOT / "docs" / "sensitivity_wide_morris_1000_results.csv", newline="",
              encoding="utf-8") as fh:
        ref = list(csv.DictReader(fh))
    morris = []
    for i in range(args.morris):
        row = evaluate_scenario(SCENARIO.canon(point_definition(sp, X[i])))
        morris.append({"point": i, "cpu_s_now": row["cpu_s"], "cpu_s_then": float(ref[i]["cpu_s"]),
                       "verdict_now": row["verdict"], "verdict_then": ref[i]["verdict"]})
        load.append(os.getloadavg()[0])
        print(json.dumps(morris[-1]), flush=True)
    so = load_spec(ROOT / "tools" / "sweeps" / f"{args.sobol_spec}.toml")
    Xs = design_matrix(so)
    k = len(so.factors)
    sobol = []
    prof = {s: cProfile.Profile() for s in ("slsqp", "sqp")}
    for i in range(k + 2):
        r = {"point": i}
        for solver in ("slsqp", "sqp"):
            d = SCENARIO.canon({**point_definition(so, Xs[i]), "solver": solver})
            prof[solver].enable()
            row = evaluate_scenario(d)
            prof[solver].disable()
            r[solver] = {"cpu_s": row["cpu_s"], "verdict": row["verdict"],
                         "power_W": row["scalars"].get("power_W")}
        sobol.append(r)
        load.append(os.getloadavg()[0])
        print(json.dumps(sobol[-1]), flush=True)
    made_of = {s: profile_counts(pstats.Stats(p), s) for s, p in prof.items()}
    made_of["eig_alone_s"] = eig_time_s()
    made_of["scenarios"] = k + 2
    rec = {"code_version": code_version(), "morris_run_code_version": json.loads(
        (ROOT / "docs" / "sensitivity_wide_morris_1000_run.json").read_text())["code_version"],
           "finished_at": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "load_1min": {"min": min(load), "max": max(load), "mean": sum(load) / len(load)},
           "cores": os.cpu_count(), "morris_points": morris, "sobol_points": sobol,
           "made_of": made_of,
           "sobol_spec": args.sobol_spec}
    atomic_write(OUT, lambda p: p.write_text(json.dumps(rec, indent=2), encoding="utf-8"))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
