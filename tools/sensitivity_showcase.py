"""Regenerate a Morris screening of docs/sensitivity.md (issue 10).

Runs the sweep ``tools/sweeps/<NAME>.toml`` (``--spec NAME``, default the 1 001-scenario showcase
``thesis_morris_1000``; ``thesis_morris`` is the small wide-range screening) on a local Dask
cluster (default: the machine's cores) into the store ``sweeps/<NAME>.sqlite`` (resumable: a rerun
computes only what is missing), writes ``sweeps/<NAME>/`` (results.csv, indices.csv/md,
indices.png, sweep.json), copies the figure to ``docs/figures/sensitivity_<NAME>.png`` (the wide
screening keeps its old name ``sensitivity_morris.png``) and rewrites the generated part of
``docs/sensitivity.md`` between the markers ``<!-- generated:NAME:start/end -->`` from the run.

    nice -n 10 python tools/sensitivity_showcase.py [--spec NAME] [--workers 2] [--scheduler ADDRESS]
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

DOC = ROOT / "docs" / "sensitivity.md"
DEFAULT_SPEC = "thesis_morris_1000"


def spec_path(name):
    return ROOT / "tools" / "sweeps" / f"{name}.toml"


def figure_path(name):
    return ROOT / "docs" / "figures" / ("sensitivity_morris.png" if name == "thesis_morris"
                                        else f"sensitivity_{name}.png")


def markers(name):
    return f"<!-- generated:{name}:start -->", f"<!-- generated:{name}:end -->"
UNITS = {"power_W": "W", "muscle_force_N": "N", "tau_m_s": "s", "inv_tau_m_1_s": "1/s",
         "max_re_lambda": "1/s", "stable": "0/1"}


def generated_text(run, analysis) -> str:
    import numpy as np
    from tabulate import tabulate

    s = json.loads((ROOT / "sweeps" / run.spec.name / "sweep.json").read_text())
    lines = [f"Run: `python tools/sensitivity_showcase.py` — {s['points']} design points "
             f"({s['distinct_points']} distinct scenarios; {s['computed_now']} computed in this "
             f"run, {s['from_store']} from the store), Morris with {run.spec.n} trajectories, "
             f"{run.spec.levels} levels, seed {run.spec.seed}; code version `{s['code_version']}`.",
             f"Wall time of the computing run: {s['wall_s']:.0f} s on {s.get('workers', '?')} local "
             f"Dask workers ({s.get('per_scenario_s', float('nan')):.2f} s of worker time per "
             "scenario, median); machine load during the run: "
             f"{s.get('load', '?')}.", "",
             "Verdicts over the design: " + ", ".join(f"{k}: {v}" for k, v in
                                                      sorted(s["verdicts"].items())) + ".", ""]
    per = s.get("per_verdict_s") or {}
    if per:
        lines += ["Worker time per scenario by verdict (median / max, s): "
                  + "; ".join(f"{k} {v['median']:.2f} / {v['max']:.1f} (n = {v['n']})"
                              for k, v in sorted(per.items()))
                  + (f"; total worker time {s['worker_s_total']:.0f} s." if s.get("worker_s_total")
                     else "."), ""]
    tau = run.Y("tau_m_s")
    mre = run.Y("max_re_lambda")
    fin = tau[np.isfinite(tau)]
    if tau.size:
        lines += [f"Over the {tau.size} design points: τm = ∞ (no root ever reaches the imaginary "
                  f"axis: stable for every delay) at {int(np.sum(np.isposinf(tau)))}; finite τm at "
                  f"{fin.size}" + (f", from {fin.min():.3g} s to {fin.max():.3g} s (median "
                                   f"{np.median(fin):.3g} s)" if fin.size else "")
                  + f". The stability constraint is active at the optimum (max Re λ within 1e-5 "
                  f"1/s of 0, the optimiser's margin being 1e-6) at "
                  f"{int(np.sum(np.isfinite(mre) & (mre > -1e-5)))} points; at the others the "
                  "optimum of the equilibrium alone is already stable.", ""]
    ranks = []
    for outp, r in analysis.items():
        if "mu_star" not in r:
            continue
        mu = np.asarray(r["mu_star"], dtype=float)
        ok = np.flatnonzero(np.isfinite(mu))
        top = ok[np.argsort(-mu[ok])][:3]
        if top.size:
            ranks.append(f"* **{outp}**: " + ", ".join(
                f"{r['names'][i]} (μ* {mu[i]:.3g}, μ {float(r['mu'][i]):+.3g})" for i in top))
    if ranks:
        lines += ["Largest three μ* per output (the ranking the text below reads):", "", *ranks, ""]
    for outp, r in analysis.items():
        if "mu_star" not in r:
            lines += [f"**{outp}**: {r['note']}", ""]
            continue
        order = np.argsort(-r["mu_star"])
        rows = [{"factor": r["names"][i], "μ*": r["mu_star"][i], "μ* 95% CI ±": r["mu_star_conf"][i],
                 "σ": r["sigma"][i], "μ": r["mu"][i]} for i in order]
        used = (f"{r['n_used']} elementary effects" if "n_effects" in r
                else f"{r['n_used']} complete trajectories")
        lines += [f"**{outp}** ({UNITS.get(outp, '')} per unit of the factor's range; {used}"
                  f"{'; ' + r['note'] if r['note'] else ''}; NaN: no finite step of that factor, "
                  "or one step only for σ and the interval)", "",
                  tabulate(rows, headers="keys", tablefmt="github", floatfmt=".3g"), ""]
    return "\n".join(lines)


def stored_run(store, spec_file):
    """The SweepRun of the spec from the rows already in ``store``, computing nothing. A design
    point matches a stored row when their definitions agree on every field the stored one has
    (Scenario fields added to the code since, at their defaults, are ignored); every point must
    match, else this stops."""
    from spine_ref.sweep import SCENARIO, SweepRun, design_matrix, load_spec, point_definition
    from spine_ref.sweepstore import SQLiteStore, canonical_json

    spec = load_spec(spec_file)
    rows = list(SQLiteStore(store).rows("WHERE sweep = ?", (spec.name,)))
    by_def = {}
    for r in rows:
        d = json.loads(r["definition_json"])
        by_def[canonical_json(d)] = r
    fields_ = set(json.loads(rows[0]["definition_json"])) if rows else set()
    X = design_matrix(spec)
    keys, got = [], {}
    for i, u in enumerate(X):
        d = SCENARIO.canon(point_definition(spec, u))
        extra = {k: v for k, v in d.items() if k not in fields_}
        if any(v is not None for v in extra.values()):
            raise SystemExit(f"design point {i}: new fields {extra} are not at their defaults")
        r = by_def.get(canonical_json({k: v for k, v in d.items() if k in fields_}))
        if r is None:
            raise SystemExit(f"design point {i} is not in the store: run without --analyse-only")
        keys.append(r["key"])
        got[r["key"]] = r
    versions = {r["code_version"] for r in got.values()}
    return SweepRun(spec=spec, X=X, keys=keys, rows=got, computed=0, reused=len(got), wall_s=0.0,
                    complete=True, version=", ".join(sorted(versions)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=DEFAULT_SPEC,
                    help=f"sweep name in tools/sweeps/ (default {DEFAULT_SPEC})")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--scheduler")
    ap.add_argument("--analyse-only", action="store_true",
                    help="compute nothing: analyse the rows in the store under the code version "
                         "recorded there (e.g. after an edit elsewhere changed the code version)")
    args = ap.parse_args(argv)
    import os
    import statistics

    from spine_ref.executor import DaskExecutor
    from spine_ref.sweep import analyse, run_sweep, write_outputs

    t0 = time.perf_counter()
    SPEC, FIG = spec_path(args.spec), figure_path(args.spec)
    START, END = markers(args.spec)
    store = ROOT / "sweeps" / f"{args.spec}.sqlite"
    if args.analyse_only:
        run = stored_run(store, SPEC)
        workers, load0, load1 = None, os.getloadavg()[0], os.getloadavg()[0]
    else:
        with DaskExecutor(scheduler=args.scheduler, n_workers=args.workers) as ex:
            workers = ex.n_workers
            load0 = os.getloadavg()[0]
            run = run_sweep(SPEC, store, ex)
            load1 = os.getloadavg()[0]
    analysis = analyse(run)
    out = write_outputs(run, ROOT / "sweeps" / run.spec.name)
    summary = json.loads((out / "sweep.json").read_text())
    el = [r["elapsed_s"] for r in run.rows.values() if r.get("elapsed_s")]
    by_verdict = {}
    for r in run.rows.values():
        if r.get("elapsed_s"):
            by_verdict.setdefault(str(r.get("verdict")), []).append(float(r["elapsed_s"]))
    summary.update({"workers": workers, "per_scenario_s": statistics.median(el) if el else None,
                    "worker_s_total": sum(el) if el else None,
                    "per_verdict_s": {k: {"n": len(v), "median": statistics.median(v),
                                          "max": max(v)} for k, v in by_verdict.items()},
                    "load": f"{load0:.1f} at the start, {load1:.1f} at the end (1-min load average, "
                            f"{os.cpu_count()} cores)",
                    "script_wall_s": time.perf_counter() - t0})
    if run.computed == 0:   # keep the timing of the run that computed the scenarios
        old = out / "sweep_computing_run.json"
        if old.exists():
            summary = {**json.loads(old.read_text()), "from_store": run.reused, "computed_now": 0}
    else:
        (out / "sweep_computing_run.json").write_text(json.dumps(summary, indent=2))
    (out / "sweep.json").write_text(json.dumps(summary, indent=2))
    FIG.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "indices.png", FIG)
    shutil.copyfile(out / "indices.csv", ROOT / "docs" / (
        "sensitivity_morris_indices.csv" if args.spec == "thesis_morris"
        else f"sensitivity_{args.spec}_indices.csv"))
    text = generated_text(run, analysis)
    doc = DOC.read_text(encoding="utf-8") if DOC.exists() else "# Sensitivity\n"
    if START not in doc:
        doc += f"\n{START}\n{END}\n"
    doc = re.sub(re.escape(START) + ".*?" + re.escape(END), lambda m: f"{START}\n{text}\n{END}",
                 doc, flags=re.S)
    DOC.write_text(doc, encoding="utf-8")
    print(f"wrote {DOC}, {FIG}; sweep wall {run.wall_s:.0f} s, {run.computed} computed")


if __name__ == "__main__":
    main()
