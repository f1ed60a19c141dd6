"""Regenerate a Morris screening or a Sobol analysis of docs/sensitivity.md (issues 10, 20, 28).

Runs the sweep ``tools/sweeps/<NAME>.toml`` (``--spec NAME``, default the 1 001-scenario showcase
``thesis_morris_1000`` around the thesis scenario; ``wide_morris_1000`` is the 1 001-scenario wide
screening, ``thesis_morris`` the earlier small wide one) on a local Dask cluster (default: the
machine's cores) into the store ``sweeps/<NAME>.sqlite`` (resumable: a rerun computes only what is
missing), writes ``sweeps/<NAME>/`` (results.csv, indices.csv/md, indices.png, sweep.json), copies
the figure to ``docs/figures/sensitivity_<NAME>.png`` (the small screening keeps its old name
``sensitivity_morris.png``) and the indices to ``docs/sensitivity_<NAME>_indices.csv``, and
rewrites the generated part of ``docs/sensitivity.md`` between the markers
``<!-- generated:NAME:start/end -->`` from the run — each design its own region and figure.
A design whose outputs include ``stable_equilibrium`` (spine_ref.studies.sweep.STABILITY_OUTPUTS) also
gets the count of each stability class, the stable fraction per factor value (a table and the
figure ``docs/figures/sensitivity_<NAME>_stable.png``) and its compact per-point results
``docs/sensitivity_<NAME>_results.csv`` (what tests/test_sensitivity_doc.py checks the region
against).

A Sobol design (``wide_sobol_<N>``: the wide screening's factors in a Saltelli design, issue 28)
gets its own text (:func:`sobol_text`): the cost per scenario measured and the projection to the
issue's target (N ≥ 1024 with second order in 30 minutes on 2 workers), S1 and ST with their
intervals per output, and the comparison with the wide Morris screening's μ* (Spearman's ρ, the
top three, the factor pairs ordered oppositely and whether the intervals resolve them); no
fraction-per-value table or figure (a Sobol design has no grid of values). Sobol designs are
nested (the first N base samples of a larger N are the smaller design), so ``--store`` may name a
larger or smaller design's store to resume from. A computing run checkpoints itself every minute
(``sweeps/<NAME>/progress.json``), so a nested prefix can be analysed while the larger run goes on
or after it stopped: ``--spec wide_sobol_256 --store sweeps/wide_sobol_1024.sqlite
--analyse-only`` finds every row stored by the run of ``wide_sobol_1024_first`` and takes that
run's record (workers, niceness, load) and the rows' own wall span for its timing line.

    nice -n 10 python tools/sensitivity_showcase.py [--spec NAME] [--workers 2] [--scheduler ADDRESS]
                                                    [--store FILE.sqlite] [--analyse-only]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from spine_ref.studies.sweep_analysis import (  # noqa: E402  (after the path)
    CONVERGENCE_FROM as LIB_CONVERGENCE_FROM, INDEX_YLIM, sobol_convergence)

DOC = ROOT / "docs" / "sensitivity.md"
DEFAULT_SPEC = "thesis_morris_1000"


def spec_path(name):
    return ROOT / "tools" / "sweeps" / f"{name}.toml"


def figure_path(name):
    return ROOT / "docs" / "figures" / ("sensitivity_morris.png" if name == "thesis_morris"
                                        else f"sensitivity_{name}.png")


def markers(name):
    return f"<!-- generated:{name}:start -->", f"<!-- generated:{name}:end -->"


def stable_figure_path(name):
    return ROOT / "docs" / "figures" / f"sensitivity_{name}_stable.png"


def run_json_path(name):
    return ROOT / "docs" / f"sensitivity_{name}_run.json"


def results_path(name):
    return ROOT / "docs" / f"sensitivity_{name}_results.csv"


UNITS = {"power_W": "W", "muscle_force_N": "N", "tau_m_s": "s", "inv_tau_m_1_s": "1/s",
         "max_re_lambda": "1/s", "stable": "0/1", "stable_equilibrium": "0/1",
         "equilibrium_feasible": "0/1", "stability_deficit_1_s": "1/s",
         "tau_m_percentile": "τm's percentile among the design's points, 0–1"}
#: the 0/1 outputs whose fraction per factor value the stable-fraction table and figure show
FRACTIONS = ("equilibrium_feasible", "stable_equilibrium", "stable")


def stability_classes(rows) -> dict:
    """Count of each stability class over design rows (store rows with the STABILITY_OUTPUTS):
    no equilibrium; an equilibrium but no stable one found (phase one's certificate); a stable
    equilibrium but no optimum found by the power starts; an optimum, by verdict."""
    out = {}
    for r in rows:
        if r.get("equilibrium_feasible") == 0.0:
            c = "no equilibrium"
        elif r.get("stable_equilibrium") == 0.0:
            c = "an equilibrium but no stable one found"
        elif r.get("power_W") is None:
            c = ("a stable equilibrium but no optimum from the power starts"
                 if r.get("stable_equilibrium") == 1.0 else f"no optimum ({r.get('status')})")
        else:
            c = f"optimum, verdict {r.get('verdict')}"
        out[c] = out.get(c, 0) + 1
    return dict(sorted(out.items()))


def rows_span(run) -> dict:
    """From the stored rows of the design's distinct scenarios (whichever runs computed them):
    their mean CPU time per scenario, s, and the wall span from the first one's start
    (finished_at − elapsed_s) to the last one's finish, s (finished_at has whole seconds)."""
    from datetime import datetime
    rows = [run.rows[k] for k in dict.fromkeys(run.keys) if k in run.rows]
    cpu = [float(r["cpu_s"]) for r in rows if r.get("cpu_s") is not None]
    t = [(datetime.fromisoformat(r["finished_at"]).timestamp(), float(r.get("elapsed_s") or 0.0))
         for r in rows if r.get("finished_at")]
    return {"rows_mean_cpu_s": sum(cpu) / len(cpu) if cpu else None, "rows_with_cpu": len(cpu),
            "rows_span_s": (max(a for a, _ in t) - min(a - e for a, e in t)) if t else None}


def progress_path(name) -> Path:
    return ROOT / "sweeps" / name / "progress.json"


def load_words(mean, lo, hi, n) -> str:
    return (f"mean {mean:.1f}, min {lo:.1f} and max {hi:.1f} over {n} samples every 15 s (1-min "
            f"load average, {os.cpu_count()} cores)")


def progress_record(name, store, started: float, workers, samples, previous=None) -> dict:
    """A computing run's checkpoint: when it started, its wall time so far, its workers and their
    niceness, the 1-min load samples so far, and how many of its design's distinct scenarios the
    store holds (rows stored by this sweep name). A run resumed from the store is a new segment:
    the ``previous`` checkpoint's other segments are kept, and ``load`` and ``wall_s`` are over
    all segments (the time between segments, when nothing ran, is not in ``wall_s``)."""
    import sqlite3
    with sqlite3.connect(store) as con:
        stored = con.execute("SELECT COUNT(*) FROM results WHERE sweep = ?", (name,)).fetchone()[0]
    start = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(started))
    seg = {"started_at": start, "wall_s": time.time() - started, "workers": workers,
           "nice": os.nice(0), "load_samples": len(samples),
           "load_mean": sum(samples) / len(samples) if samples else None,
           "load_min": min(samples) if samples else None,
           "load_max": max(samples) if samples else None}
    segs = [g for g in (previous or {}).get("segments", []) if g["started_at"] != start] + [seg]
    with_load = [g for g in segs if g["load_samples"]]
    n = sum(g["load_samples"] for g in with_load)
    return {"sweep": name, "started_at": segs[0]["started_at"],
            "checkpoint_at": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "wall_s": sum(g["wall_s"] for g in segs), "workers": workers, "nice": os.nice(0),
            "stored_rows_of_this_sweep": stored, "segments": segs,
            "load": load_words(sum(g["load_mean"] * g["load_samples"] for g in with_load) / n,
                               min(g["load_min"] for g in with_load),
                               max(g["load_max"] for g in with_load), n) + (
                f" in {len(segs)} runs resumed from one another" if len(segs) > 1 else "")
            if n else None}


def write_progress(name, store, started, workers, samples) -> None:
    from spine_ref.base.files import atomic_write
    p = progress_path(name)
    previous = json.loads(p.read_text(encoding="utf-8")) if p.exists() else None
    if previous is not None and "segments" not in previous:   # a one-run checkpoint of before
        m = re.match(r"mean ([\d.]+), min ([\d.]+) and max ([\d.]+) over (\d+) samples",
                     previous.get("load") or "")
        previous = {"segments": [{
            "started_at": previous["started_at"], "wall_s": previous["wall_s"],
            "workers": previous["workers"], "nice": previous["nice"],
            "load_samples": int(m.group(4)) if m else 0,
            "load_mean": float(m.group(1)) if m else None,
            "load_min": float(m.group(2)) if m else None,
            "load_max": float(m.group(3)) if m else None}]}
    rec = progress_record(name, store, started, workers, samples, previous)
    atomic_write(p, lambda q: q.write_text(json.dumps(rec, indent=2), encoding="utf-8"))


def checkpointer(name, store, started, workers):
    """run_sweep's on_load_sample for a computing run: run_sweep samples the 1-min load every
    LOAD_EVERY_S (15 s); at every CHECKPOINT_SAMPLES-th sample (a minute) a checkpoint of the run
    (write_progress) for a nested prefix analysed while it goes on or after it was stopped."""
    def checkpoint(samples):
        if len(samples) % CHECKPOINT_SAMPLES == 0:
            write_progress(name, store, started, workers, samples)
    return checkpoint


def computing_runs(run) -> list[dict]:
    """The records of the other sweeps whose rows make up ``run`` when none of its rows was stored
    under its own name (a nested prefix of a larger design, analysed from that design's store):
    each one's last checkpoint (progress.json), else []. A sweep without a checkpoint stops
    here: the text would have no timing to give. So does a prefix whose rows several sweeps
    stored: its text names one computing run, and would give the others' rows its timing."""
    names = sorted({r.get("sweep") for r in run.rows.values()})
    if run.spec.name in names:
        return []
    if len(names) > 1:
        raise SystemExit(f"the rows of {run.spec.name} were stored by {len(names)} sweeps "
                         f"({', '.join(map(str, names))}): its timing line names one computing "
                         "run; analyse a prefix of one run's rows")
    out = []
    for n in names:
        p = progress_path(n)
        if not p.exists():
            raise SystemExit(f"the rows of {run.spec.name} were stored by the sweep {n}, which "
                             f"left no checkpoint {p}: its timing is unknown")
        out.append({**json.loads(p.read_text(encoding="utf-8")),
                    "rows_in_this_design": sum(r.get("sweep") == n for r in run.rows.values())})
    return out


def design_rows(run):
    """The store row of every design point, in design order (repeated points repeated)."""
    return [run.rows.get(k, {}) for k in run.keys]


def fraction_text(run, outputs=FRACTIONS) -> list[str]:
    """The stable fraction per factor value as a GitHub table (one row per factor and value)."""
    from tabulate import tabulate
    from spine_ref.studies.sweep import level_fractions

    outputs = [o for o in outputs if o in run.spec.outputs]
    fr = {o: level_fractions(run, o) for o in outputs}
    rows = []
    for f in run.spec.factors:
        for i, (val, m, n) in enumerate(fr[outputs[0]][f.name]):
            row = {"factor": f.name, "value": val if isinstance(val, str) else f"{val:.4g}"}
            for o in outputs:
                _, mo, no = fr[o][f.name][i]
                row[f"{o} fraction"] = mo
                row[f"n ({o})"] = no
            rows.append(row)
    return ["Fraction of the design points at each factor value with an equilibrium "
            "(`equilibrium_feasible`), with a stable equilibrium (`stable_equilibrium`) and with "
            "the verdict stable (`stable`); n counts the points where the output is defined:", "",
            tabulate(rows, headers="keys", tablefmt="github", floatfmt=".3f"), ""]


def write_results_csv(run, path):
    """The compact per-point results (factor values, verdict, the spec's outputs to 10 significant
    digits, CPU time, s to the ms) of every design point, in design order: what the generated region is
    checked against."""
    import csv

    from spine_ref.base.files import atomic_write

    outs = [o for o in run.spec.outputs]
    cols = (["point"] + [f.name for f in run.spec.factors] + ["verdict"] + outs
            + ["tau_m_s", "omega_c_rad_s", "p1_min_abscissa_1_s", "cpu_s"])
    Y = {o: run.Y(o) for o in outs + ["tau_m_s", "omega_c_rad_s", "p1_min_abscissa_1_s"]}

    def w(p):
        with open(p, "w", newline="", encoding="utf-8") as fh:
            wr = csv.writer(fh)
            wr.writerow(cols)
            for i, (u, k) in enumerate(zip(run.X, run.keys)):
                r = run.rows.get(k, {})
                wr.writerow([i] + [f.value(float(x)) for f, x in zip(run.spec.factors, u)]
                            + [r.get("verdict")]
                            + [f"{float(Y[o][i]):.10g}" for o in outs + [
                                "tau_m_s", "omega_c_rad_s", "p1_min_abscissa_1_s"]]
                            + [None if r.get("cpu_s") is None else f"{r['cpu_s']:.3f}"])
    atomic_write(Path(path), w)


def starts_path(name):
    return ROOT / "docs" / f"sensitivity_{name}_starts.csv"


def write_starts_csv(run, path):
    """Per distinct scenario of the design (at its first design point) its wall time and each
    power start's SLSQP exit status, iterations and wall time, from the stored result (a scenario
    without starts — no equilibrium, or no stable one — gets one row without a start): what the
    paragraph "Where a scenario's time goes" is computed from."""
    import csv

    from spine_ref.base.files import atomic_write

    first = {}
    for i, k in enumerate(run.keys):
        first.setdefault(k, i)

    def w(p):
        with open(p, "w", newline="", encoding="utf-8") as fh:
            wr = csv.writer(fh)
            wr.writerow(["point", "elapsed_s", "method", "start", "exit_status", "iterations",
                         "time_s", "feasible", "power_W"])
            for k, i in first.items():
                r = run.rows.get(k, {})
                res = json.loads(r.get("result_json") or "null") or {}
                opt = res.get("optimization") or {}
                el = f"{float(r['elapsed_s']):.4f}"
                starts = opt.get("starts") or []
                if not starts:
                    wr.writerow([i, el, "", "", "", "", "", "", ""])
                for st in starts:
                    pw = st.get("power_W")
                    wr.writerow([i, el, opt.get("method"), st.get("index"), st.get("exit_status"),
                                 st.get("iterations"), f"{float(st['time_s']):.4f}",
                                 int(bool(st.get("feasible"))),
                                 "" if pw is None else f"{float(pw):.12g}"])
    atomic_write(Path(path), w)


#: SLSQP's exit statuses (scipy.optimize's messages) as the paragraph names them
SLSQP_EXITS = {0: "converged", 8: "a failed line search (exit 8, positive directional "
               "derivative)", 9: "the iteration limit (exit 9, fmincon's MaxIterations 1000)"}
#: the share of converged starts with the most iterations the paragraph isolates (its tail)
TAIL_SHARE = 0.1


def starts_text(path) -> list[str]:
    """The paragraph on where a scenario's time goes, from write_starts_csv's file."""
    import csv

    import numpy as np

    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or any(r["method"] not in ("SLSQP", "") for r in rows):
        return []
    wall = sum(float(r["elapsed_s"]) for r in {r["point"]: r for r in rows}.values())
    st = [r for r in rows if r["start"] != ""]
    t = np.array([float(r["time_s"]) for r in st])
    ex = np.array([int(r["exit_status"]) for r in st])
    it = np.array([int(r["iterations"]) for r in st])
    if not (ex == 0).any() or t.sum() <= 0:   # nothing converged: no tail to speak of
        return []
    by = {e: float(t[ex == e].sum()) / t.sum() for e in SLSQP_EXITS}
    other = 1.0 - sum(by.values())
    conv = ex == 0
    k = float(np.quantile(it[conv], 1.0 - TAIL_SHARE, method="higher"))
    tail = conv & (it >= k)
    n_sc = len({r["point"] for r in rows})
    return [f"**Where a scenario's time goes** (the stored per-start records of the design's "
            f"{n_sc} distinct scenarios, [`docs/{Path(path).name}`]({Path(path).name})): the "
            f"power starts (the seeded ones and any rescue starts from phase one's point) take "
            f"{100 * t.sum() / wall:.0f} % of the scenarios' wall time in all "
            f"(the rest: the model's set-up, phase one, the delay margin and the loads). Of the starts' "
            f"time, {100 * by[0]:.0f} % is in the {int(conv.sum())} starts that converged, "
            f"{100 * by[8]:.0f} % in the {int((ex == 8).sum())} that ended on {SLSQP_EXITS[8]}, "
            f"{100 * by[9]:.1f} % in the {int((ex == 9).sum())} that reached "
            f"{SLSQP_EXITS[9]}, {100 * other:.2f} % in the {int((~np.isin(ex, list(SLSQP_EXITS))).sum())} "
            f"others. A converged start takes a median of {np.median(it[conv]):.0f} iterations "
            f"({1e3 * np.median(t[conv] / np.maximum(it[conv], 1)):.1f} ms each, wall), but those "
            f"of {k:.0f} iterations or more ({100 * tail.sum() / conv.sum():.0f} % of them) take "
            f"{100 * t[tail].sum() / t[conv].sum():.0f} % of the converged starts' time: the cost "
            "is carried by starts that converge slowly, not by starts that fail, so stopping the "
            "failing starts early would not approach the target. " + one_start_words(rows, wall),
            ""]


def one_start_words(rows, wall) -> str:
    """What one seeded start instead of all would give, from the per-start record: at how many
    of the scenarios with a feasible start the first start alone reaches the best power (to
    SAME_OPTIMUM_REL), and the cost of a scenario with its first start only (its time outside
    the starts kept) against today's."""
    from spine_ref.analysis.optimality import SAME_OPTIMUM_REL
    by = {}
    for r in rows:
        if r["start"] != "":
            by.setdefault(r["point"], []).append(r)
    hit = n = 0
    for rs in by.values():
        feas = [float(r["power_W"]) for r in rs if r["feasible"] == "1" and r["power_W"] != ""]
        if not feas:
            continue
        n += 1
        first = next(r for r in rs if r["start"] == "0")
        hit += first["feasible"] == "1" and abs(float(first["power_W"]) - min(feas)) <= \
            SAME_OPTIMUM_REL * abs(min(feas))
    starts = sum(float(r["time_s"]) for rs in by.values() for r in rs)
    first = sum(float(r["time_s"]) for rs in by.values() for r in rs if r["start"] == "0")
    cheaper = wall / (wall - starts + first)
    return (f"Nor would fewer starts: the first seeded start alone reaches the best power (to "
            f"{SAME_OPTIMUM_REL:g} relative) at {100 * hit / n:.0f} % of the {n} scenarios with a "
            f"feasible start, and a scenario of one start would cost {cheaper:.1f}× less, not "
            "the cut the target needs.")


def generated_text(run, analysis) -> str:
    import numpy as np
    from tabulate import tabulate

    s = json.loads((ROOT / "sweeps" / run.spec.name / "sweep.json").read_text())
    opt = "" if run.spec.name == DEFAULT_SPEC else f" --spec {run.spec.name}"
    lines = [f"Run: `python tools/sensitivity_showcase.py{opt}` — {s['points']} design points "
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
    cpu = s.get("per_verdict_cpu_s") or {}
    if cpu:
        lines += ["CPU time per scenario on its worker thread by verdict (median / max, s): "
                  + "; ".join(f"{k} {v['median']:.2f} / {v['max']:.1f} (n = {v['n']})"
                              for k, v in sorted(cpu.items()))
                  + f"; total {s['cpu_s_total']:.0f} s of CPU"
                  + (f", {s['cpu_s_total'] / s['wall_s']:.2f} workers busy on average over the "
                     "sweep's wall time." if s.get("wall_s") else "."), ""]
    if "stable_equilibrium" in run.spec.outputs:
        cls = stability_classes(design_rows(run))
        lines += ["Stability classes: " + "; ".join(f"{k}: {v}" for k, v in cls.items())
                  + " (of the design points; no equilibrium: the equilibrium LP is infeasible; "
                  "no stable one found: phase one's certificate; a stable equilibrium is the "
                  "optimum or phase one's stable point).", ""]
        d = run.Y("stability_deficit_1_s")
        pos = d[np.isfinite(d) & (d > 0)]
        if pos.size:
            lines += [f"Where no stable equilibrium was found ({pos.size} points) phase one's "
                      f"smallest spectral abscissa is {pos.min():.3g} … {pos.max():.3g} 1/s "
                      f"(median {np.median(pos):.3g} 1/s).", ""]
        lines += fraction_text(run)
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


#: the Morris screening a Sobol design of the same factors is compared with (its indices file)
MORRIS_OF = {"wide_sobol": "wide_morris_1000"}
#: the issue's target (issue 28): Saltelli N ≥ 1024 with second-order indices (N·(2k + 2) ≥ 26 000
#: scenarios at k = 12) in under 30 minutes on 2 local workers
TARGET_N, TARGET_WALL_S, TARGET_WORKERS = 1024, 30 * 60, 2


def morris_name(name):
    """The Morris screening a Sobol sweep ``name`` (``wide_sobol_<N>``) is compared with."""
    return next((m for prefix, m in MORRIS_OF.items() if name.startswith(prefix)), None)


def morris_indices(name) -> dict:
    """{output: {factor: μ*}} of a committed Morris indices file (docs/sensitivity_<name>_indices.csv)."""
    import csv
    out = {}
    with open(ROOT / "docs" / f"sensitivity_{name}_indices.csv", newline="",
              encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            v = float(r["mu_star"]) if r["mu_star"] not in ("", "nan") else float("nan")
            out.setdefault(r["output"], {})[r["factor"]] = v
    return out


def ranks(values: dict) -> dict:
    """Rank 1 = largest, of {name: value} (NaN last; ties by order given): what the text prints."""
    import math
    order = sorted(values, key=lambda f: (math.isnan(values[f]), -values[f]
                                          if not math.isnan(values[f]) else 0.0))
    return {f: i + 1 for i, f in enumerate(order)}


def spearman(a: dict, b: dict) -> float:
    """Spearman's rank correlation of two {factor: value} over their common finite factors
    (scipy.stats.spearmanr: tied values get their mean rank); NaN with fewer than 3 factors."""
    import math

    from scipy import stats
    common = [f for f in a if f in b and math.isfinite(a[f]) and math.isfinite(b[f])]
    if len(common) < 3:
        return math.nan
    if len({a[f] for f in common}) == 1 or len({b[f] for f in common}) == 1:
        return math.nan          # a constant ranking has no correlation
    return float(stats.spearmanr([a[f] for f in common], [b[f] for f in common]).statistic)


def top3(values: dict, rank: dict) -> str:
    """The (at most) three largest positive values' names by ``rank``; "none" when none is > 0
    (a ranking of zeros says nothing)."""
    pos = [f for f in sorted(values, key=rank.get) if values[f] > 0]
    return ", ".join(pos[:3]) or "none"


def discordant_pairs(st: dict, conf: dict, mu: dict):
    """Factor pairs that ST and μ* order oppositely, and how many of them the Sobol intervals
    resolve (the intervals ST ± half-width do not overlap)."""
    import itertools
    import math
    fs = [f for f in st if math.isfinite(st[f]) and math.isfinite(mu.get(f, math.nan))]
    pairs = [(f, g) for f, g in itertools.combinations(fs, 2)
             if (st[f] - st[g]) * (mu[f] - mu[g]) < 0]
    resolved = [(f, g) for f, g in pairs
                if abs(st[f] - st[g]) > conf[f] + conf[g]]
    return pairs, resolved


def sobol_text(run, analysis) -> str:
    """The generated region of a Sobol sweep: run, cost, the issue's target against the measured
    cost, verdicts and stability classes, per output S1/ST with intervals, and the comparison
    with the Morris screening of the same factors."""
    import math

    import numpy as np
    from tabulate import tabulate

    s = json.loads((ROOT / "sweeps" / run.spec.name / "sweep.json").read_text())
    sp = run.spec
    k = len(sp.factors)
    rows_per = 2 * k + 2 if sp.calc_second_order else k + 2
    cpu = [float(r["cpu_s"]) for r in run.rows.values() if r.get("cpu_s") is not None]
    mean_cpu = sum(cpu) / len(cpu)
    by = s.get("computed_by")
    if by:     # a nested prefix of a larger design's run (computing_runs)
        c = by[0]
        how = (f"every one computed by the run of `{c['sweep']}` (tools/sweeps/{c['sweep']}.toml, "
               f"whose first {sp.n} base samples these are; started {c['started_at']}, "
               f"{c['stored_rows_of_this_sweep']:,} of its distinct scenarios stored at its last "
               f"checkpoint {c['checkpoint_at']}), read from its store with `--store … "
               f"--analyse-only`")
        wall = (f"Wall span of these rows in that run: {s['wall_s']:.0f} s on {c['workers']} local "
                f"Dask workers at nice {c['nice']}; machine load during that run (to its last "
                f"checkpoint): {c['load']} — the machine is shared, so the wall time says more "
                "about the other jobs than about the model.")
    else:
        how = (f"{s['computed_now']} computed in the computing run, {s['from_store']} taken from "
               "the store")
        wall = (f"Wall time of the computing run: {s['wall_s']:.0f} s on {s.get('workers', '?')} "
                f"local Dask workers at nice 10 for its {s['computed_now']} scenarios; machine load "
                f"during the run: {s.get('load', '?')} — the machine is shared, so the wall time "
                "says more about the other jobs than about the model.")
    lines = [f"Run: `python tools/sensitivity_showcase.py --spec {sp.name}` — {s['points']} design "
             f"points ({s['distinct_points']} distinct scenarios: a categorical factor's AB_i row "
             f"repeats A where B has the same level; {how}), Sobol (Saltelli) with N = {sp.n} base "
             f"samples × ({k} + 2) rows, second order {'yes' if sp.calc_second_order else 'no'}, "
             f"seed {sp.seed}; code version `{s['code_version']}`.",
             wall,
             f"CPU time per scenario on its worker thread: {mean_cpu:.2f} s on average, "
             f"{statistics_median(cpu):.2f} s median, over the {len(cpu)} distinct scenarios of "
             f"the design ({sum(cpu):.0f} s in all, from the stored rows, whichever run computed "
             "them).", ""]
    lines += ["Verdicts over the design: " + ", ".join(f"{kk}: {v}" for kk, v in
                                                    sorted(s["verdicts"].items())) + ".", ""]
    per = s.get("per_verdict_cpu_s") or {}
    if per:
        lines += ["CPU time per scenario on its worker thread by verdict (median / max, s): "
                  + "; ".join(f"{kk} {v['median']:.2f} / {v['max']:.1f} (n = {v['n']})"
                              for kk, v in sorted(per.items())) + ".", ""]
    if "stable_equilibrium" in sp.outputs:
        cls = stability_classes(design_rows(run))
        lines += ["Stability classes: " + "; ".join(f"{kk}: {v}" for kk, v in cls.items())
                  + " (of the design points).", ""]
    # the target against the measured cost
    full2, full1 = TARGET_N * (2 * k + 2), TARGET_N * (k + 2)
    need = TARGET_WALL_S * TARGET_WORKERS / full2
    lines += [f"**The issue's target is not reached.** N ≥ {TARGET_N} with second-order indices is "
              f"{full2:,} scenarios ({full1:,} without second order); at the {mean_cpu:.2f} s of CPU "
              f"per scenario measured here that is {full2 * mean_cpu / TARGET_WORKERS / 3600:.1f} h "
              f"of wall on {TARGET_WORKERS} fully available cores ({full1 * mean_cpu / TARGET_WORKERS / 3600:.1f} h "
              f"without second order), against the target's {TARGET_WALL_S // 60} minutes, which "
              f"would need ≤ {need:.3f} s per scenario ({mean_cpu / need:.1f}× less than measured). "
              f"This run's N = {sp.n} is {rows_per * sp.n} design points.", ""]
    lines += starts_text(starts_path(sp.name))
    lines += cost_probe_text(mean_cpu, need)
    mor = morris_indices(morris_name(sp.name)) if morris_name(sp.name) else {}
    comp = []
    for outp, r in analysis.items():
        if "ST" not in r:
            lines += [f"**{outp}**: {r['note']}", ""]
            continue
        names = r["names"]
        st = {f: float(r["ST"][i]) for i, f in enumerate(names)}
        stc = {f: float(r["ST_conf"][i]) for i, f in enumerate(names)}
        order = sorted(range(len(names)), key=lambda i: (not np.isfinite(r["ST"][i]),
                                                         -np.nan_to_num(r["ST"][i])))
        rows = [{"factor": names[i], "S1": r["S1"][i], "S1 95% CI ±": r["S1_conf"][i],
                 "ST": r["ST"][i], "ST 95% CI ±": r["ST_conf"][i],
                 "base samples": r["n_base"][i]} for i in order]
        lines += [f"**{outp}** ({UNITS.get(outp, '')}; "
                  + (r["note"] if r["note"] else f"every point finite: SALib's sobol.analyze on "
                     f"all {sp.n} base samples")
                  + "; 95 % bootstrap intervals, 1000 resamples)", "",
                  tabulate(rows, headers="keys", tablefmt="github", floatfmt=".3g"), ""]
        if outp in mor:
            mu = mor[outp]
            rs, rm = ranks(st), ranks(mu)
            pairs, resolved = discordant_pairs(st, stc, mu)
            sig = [f for f in names if st[f] - stc[f] > 0]
            comp.append({"output": outp, "ρ (ST, μ*)": spearman(st, mu),
                         "top 3 by ST": top3(st, rs),
                         "top 3 by μ*": top3(mu, rm),
                         "median ST 95% CI ± (ST > 0)": float(np.median(
                             [stc[f] for f in names if st[f] > 0])) if any(
                             st[f] > 0 for f in names) else math.nan,
                         "ST interval above 0": len(sig),
                         "pairs ordered oppositely": len(pairs),
                         "of them resolved by the ST intervals": len(resolved)})
    if "tau_m_percentile" in sp.outputs and plot_tau_m(run, tau_m_figure_path(sp.name)):
        fig = tau_m_figure_path(sp.name).name
        lines += [f"![The delay margin τm against Gp (coloured by b) and against b (coloured by "
                  f"Gp) at the design's A and B rows, log axis, the 60 ms reflex limit dashed]"
                  f"(figures/{fig})", ""]
    lines += convergence_text(run, analysis)
    if comp:
        lines += [f"Agreement with the Morris screening of the same factors "
                  f"(`{morris_name(sp.name)}`, μ* from "
                  f"docs/sensitivity_{morris_name(sp.name)}_indices.csv): Spearman's rank "
                  "correlation of ST and μ* over the 12 factors; the three largest by each; how "
                  "many factors have an ST interval above 0; how many factor pairs the two order "
                  "oppositely, and how many of those the ST intervals resolve (the intervals of the "
                  "two do not overlap); and the median half-width of the ST intervals of the factors "
                  "with ST > 0:", "",
                  tabulate(comp, headers="keys", tablefmt="github", floatfmt=".2f"), ""]
    return "\n".join(lines)


#: a checkpoint (progress.json) at every 4th of run_sweep's load samples, 15 s
#: (spine_ref.studies.sweep.LOAD_EVERY_S) apart: one a minute
CHECKPOINT_SAMPLES = 4
#: the smallest prefix the convergence table shows (spine_ref.studies.sweep_analysis's)
CONVERGENCE_FROM = LIB_CONVERGENCE_FROM
#: the convergence figure's ST axis (plot_convergence): the indices figure's
YLIM_CONVERGENCE = INDEX_YLIM


def convergence_figure_path(name):
    return ROOT / "docs" / "figures" / f"sensitivity_{name}_convergence.png"


def plot_convergence(run, conv, path) -> None:
    """ST ± interval against N' per factor, one panel per output (log2 axis)."""
    import numpy as np
    from spine_ref.pipeline.plots import pyplot
    plt = pyplot()
    names = [f.name for f in run.spec.factors]
    outs = list(conv)
    ncol = 4
    nrow = -(-len(outs) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.6 * nrow), squeeze=False)
    for ax, o in zip(axes.flat, outs):
        sizes = sorted(conv[o])
        for i, f in enumerate(names):
            st = np.array([conv[o][m][0][i] for m in sizes])
            ci = np.array([conv[o][m][1][i] for m in sizes])
            ax.errorbar(np.array(sizes) * (1 + 0.03 * (i - len(names) / 2)), st, yerr=ci,
                        marker="o", ms=3, lw=0.8, capsize=2, label=f, color=f"C{i % 10}",
                        ls="-" if i < 10 else "--")
        ax.set_xscale("log", base=2)
        ax.set_xticks(sizes)
        ax.set_xticklabels([str(m) for m in sizes])
        ax.axhline(0.0, color="0.6", lw=0.6)
        # ST is a share of variance (0 … 1); estimates far outside are the estimator's noise at
        # few base samples (1/τm's heavy tail gives 1e5): the axis keeps the shares readable
        lo, hi = YLIM_CONVERGENCE
        vals = np.concatenate([conv[o][m][0] for m in sizes])
        ax.set_ylim(lo, hi)
        if np.any((vals < lo) | (vals > hi)):
            ax.text(0.02, 0.96, f"axis clipped to {lo:g} … {hi:g}", transform=ax.transAxes,
                    fontsize=7, va="top", color="C3")
        ax.set_title(o, fontsize=9)
        ax.set_xlabel("base samples N'", fontsize=8)
        ax.set_ylabel("ST (95 % interval)", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(outs):]:
        ax.axis("off")
    h, lab = axes.flat[0].get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncol=6, fontsize=7)
    fig.suptitle(f"{run.spec.name}: total indices on the nested prefixes of the design",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.97))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tau_m_figure_path(name):
    return ROOT / "docs" / "figures" / f"sensitivity_{name}_tau_m.png"


def ab_rows(spec, n_points):
    """The design rows of a Saltelli design's A and B samples: per base sample the first and the
    last of its k + 2 rows (2k + 2 with second order)."""
    import numpy as np
    k = len(spec.factors)
    step = 2 * k + 2 if spec.calc_second_order else k + 2
    return np.r_[np.arange(0, n_points, step), np.arange(step - 1, n_points, step)]


def plot_tau_m(run, path) -> bool:
    """τm against Gp and against b at the design's A and B rows (independent uniform samples of
    every factor), coloured by the other gain, on a log axis with the reflex limit drawn; τm = ∞
    (stability independent of the delay) in a band above the axis's finite values, τm = 0 and
    points without an optimum left out. False (nothing drawn) where the design lacks τm or
    either gain."""
    import numpy as np
    from spine_ref.analysis.tdinvest import TAU_MIN_REFLEX
    from spine_ref.pipeline.plots import pyplot, save
    sp = run.spec
    names = [f.name for f in sp.factors]
    if "Gp" not in names or "b" not in names:
        return False
    rows = ab_rows(sp, len(run.X))
    tau = run.Y("tau_m_s")[rows]
    val = {f: np.array([sp.factors[names.index(f)].value(float(run.X[i, names.index(f)]))
                        for i in rows]) for f in ("Gp", "b")}
    fin = np.isfinite(tau) & (tau > 0)
    inf = np.isinf(tau)
    if not fin.any():
        return False
    top = float(tau[fin].max()) * 4.0
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (x, c) in zip(axes, (("Gp", "b"), ("b", "Gp"))):
        sc = ax.scatter(val[x][fin], tau[fin], c=val[c][fin], s=9, cmap="viridis",
                        label="τm (finite)")
        ax.scatter(val[x][inf], np.full(int(inf.sum()), top), c=val[c][inf], s=12,
                   marker="^", cmap="viridis", vmin=sc.norm.vmin, vmax=sc.norm.vmax,
                   label="τm = ∞ (delay-independent)")
        ax.axhline(TAU_MIN_REFLEX, color="C3", lw=0.9, ls="--",
                   label=f"reflex limit {TAU_MIN_REFLEX * 1e3:.0f} ms")
        ax.set_yscale("log")
        ax.set_xlabel(x)
        ax.set_ylabel("delay margin τm (s)")
        fig.colorbar(sc, ax=ax, label=c)
        ax.legend(fontsize=7, loc="lower left" if x == "Gp" else "lower right")
    fig.suptitle(f"{sp.name}: the delay margin at the design's A and B rows "
                 f"({int(fin.sum())} finite, {int(inf.sum())} infinite, of {len(rows)})",
                 fontsize=9)
    save(fig, path)
    return True


def convergence_text(run, analysis) -> list[str]:
    """How the indices settle with N: per output, on each nested prefix N', Spearman's ρ of its
    ST with the full design's over the 12 factors and the median ST interval half-width of the
    factors with ST > 0 at the full N; the figure of ST against N'."""
    import math

    import numpy as np
    from tabulate import tabulate
    sp = run.spec
    if sp.calc_second_order or sp.n < 2 * CONVERGENCE_FROM:
        return []
    # write_outputs computed it (indices_convergence.csv), from the library's CONVERGENCE_FROM
    conv = run.convergence or sobol_convergence(run, start=CONVERGENCE_FROM)
    plot_convergence(run, conv, convergence_figure_path(sp.name))
    names = [f.name for f in sp.factors]
    rows = []
    for o in sp.outputs:
        full = np.asarray(analysis[o]["ST"], dtype=float)
        if not np.isfinite(full).any():
            continue
        pos = [i for i in range(len(names)) if full[i] > 0]
        row = {"output": o}
        for m in sorted(conv[o]):
            st, ci = conv[o][m]
            row[f"ρ at N' = {m}"] = spearman(dict(zip(names, st)), dict(zip(names, full)))
            row[f"± at N' = {m}"] = (float(np.median([ci[i] for i in pos])) if pos
                                     else math.nan)
        rows.append(row)
    return [f"**How the indices settle with N.** The first N' base samples of this design are the "
            f"complete design of N' (nested), so each prefix N' = {CONVERGENCE_FROM}, "
            f"{2 * CONVERGENCE_FROM}, … {sp.n} gets the same analysis (the same estimators and "
            "seeded resamples): per output, Spearman's ρ of the prefix's ST with the full N's over "
            "the 12 factors, and the median 95 % half-width (±) of the ST of the factors whose ST "
            f"is above 0 at N = {sp.n}. Figure: "
            f"[`docs/figures/sensitivity_{sp.name}_convergence.png`](figures/sensitivity_"
            f"{sp.name}_convergence.png).", "",
            tabulate(rows, headers="keys", tablefmt="github", floatfmt=".2f"), ""]


#: the record of tools/sobol_cost_probe.py
COST_PROBE = ROOT / "docs" / "sensitivity_wide_sobol_cost_probe.json"


def cost_probe_text(mean_cpu, need) -> list[str]:
    """What tools/sobol_cost_probe.py measured: the Morris points re-timed (today's code and load
    against the Morris run's record) and the Sobol base sample with SLSQP and with the SQP."""
    if not COST_PROBE.exists():
        return []
    c = json.loads(COST_PROBE.read_text(encoding="utf-8"))
    m = c["morris_points"]
    ratios = [p["cpu_s_now"] / p["cpu_s_then"] for p in m]
    now, then = sum(p["cpu_s_now"] for p in m), sum(p["cpu_s_then"] for p in m)
    so = c["sobol_points"]
    a, b = sum(p["slsqp"]["cpu_s"] for p in so), sum(p["sqp"]["cpu_s"] for p in so)
    per = sorted(p["slsqp"]["cpu_s"] / p["sqp"]["cpu_s"] for p in so)
    same = sum(p["slsqp"]["verdict"] == p["sqp"]["verdict"] for p in so)
    both = [p for p in so if p["slsqp"]["power_W"] is not None and p["sqp"]["power_W"] is not None
            and p["slsqp"]["power_W"] == p["slsqp"]["power_W"]]
    dp = max((abs(p["sqp"]["power_W"] - p["slsqp"]["power_W"]) / abs(p["slsqp"]["power_W"])
              for p in both), default=float("nan"))
    ld = c["load_1min"]
    return [f"**What the cost per scenario is made of** (`python tools/sobol_cost_probe.py`, "
            f"{c['finished_at']}, code version `{c['code_version']}`, 1-min load "
            f"{ld['min']:.1f}–{ld['max']:.1f} on {c['cores']} cores): the first {len(m)} points of "
            f"the wide Morris design run again today took {now:.1f} s of CPU against the "
            f"{then:.1f} s its run recorded (code version `{c['morris_run_code_version']}`), "
            f"{min(ratios):.1f}–{max(ratios):.1f}× per point — so part of the Sobol run's cost "
            "per scenario is today's code or today's load (CPU time on a shared, loaded machine "
            "is not the quiet machine's), not the design. The first base sample of the Sobol "
            f"design ({len(so)} rows) with the project's SQP (`solver = \"sqp\"`) instead of "
            f"SLSQP: {b:.1f} s against {a:.1f} s of CPU ({a / b:.2f}× in all; per point "
            f"{per[0]:.2f}–{per[-1]:.2f}×), the same verdict at {same} of {len(so)} points, "
            f"powers within {dp:.1e} relative where both have one — far from the "
            f"{mean_cpu / need:.0f}× the target needs. The sweeps keep SLSQP (the default).", ""
            ] + made_of_text(c, need)


def made_of_text(c: dict, need: float) -> list[str]:
    """The probe's part (3): eigen-solver calls and inner solves per scenario of each solver, and
    the floor the decompositions alone set against the per-scenario cost the target allows."""
    m = c.get("made_of")
    if not m:
        return []
    n, t = m["scenarios"], m["eig_alone_s"]
    part = {}
    for s in ("slsqp", "sqp"):
        r = m[s]
        part[s] = (r["eig"]["calls"] / n, 100 * r["eig"]["cpu_s"] / r["total_cpu_s"],
                   r["inner"]["calls"] / n, 100 * r["inner"]["cpu_s"] / r["total_cpu_s"])
    floor = min(part["slsqp"][0], part["sqp"][0]) * t
    (e1, pe1, i1, pi1), (e2, pe2, i2, pi2) = part["slsqp"], part["sqp"]
    return [f"**What one scenario is made of** (the same probe, counted under cProfile on those "
            f"{n} scenarios): with SLSQP {e1:.0f} eigen-solver calls per scenario ({pe1:.0f} % of "
            f"its CPU) and {i1:.0f} calls of SLSQP's compiled core ({pi1:.0f} %); with the SQP "
            f"{e2:.0f} eigen-solver calls ({pe2:.0f} %) and {i2:.0f} QP solves ({pi2:.0f} %). "
            f"One decomposition of the thesis scenario's 36 × 36 state matrix alone takes "
            f"{t * 1e6:.0f} µs of CPU on this machine today, so the fewer of the two counts costs "
            f"{floor:.2f} s per scenario in decompositions alone, {floor / need:.1f}× the "
            f"{need:.3f} s the target allows: at this machine's speed today even an optimiser "
            "that cost nothing besides its spectral evaluations would miss the target, and the "
            "inner solves are the larger part of what is spent. Reaching it takes fewer spectral "
            "evaluations per scenario (fewer starts or iterations, which would change what a "
            "verdict means), an inner solve far cheaper than either, and a faster machine.", ""]


def statistics_median(v):
    import statistics
    return statistics.median(v)


def stored_run(store, spec_file):
    """The SweepRun of the spec from the rows already in ``store``, computing nothing
    (spine_ref.studies.sweep.run_from_store: matched by definition, whatever code version stored
    them); its input errors end the tool with their one line."""
    from spine_ref.base.errors import SpineRefInputError
    from spine_ref.studies.sweep import run_from_store
    try:
        return run_from_store(spec_file, store)
    except SpineRefInputError as exc:
        raise SystemExit(str(exc)) from None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=DEFAULT_SPEC,
                    help=f"sweep name in tools/sweeps/ (default {DEFAULT_SPEC})")
    ap.add_argument("--workers", type=int)
    ap.add_argument("--scheduler")
    ap.add_argument("--store", help="the results store (default sweeps/<NAME>.sqlite); e.g. a "
                    "larger nested Sobol design's store, whose first base samples are this one's")
    ap.add_argument("--analyse-only", action="store_true",
                    help="compute nothing: analyse the rows in the store under the code version "
                         "recorded there (e.g. after an edit elsewhere changed the code version)")
    args = ap.parse_args(argv)
    import os
    import statistics

    from spine_ref.studies.executor import DaskExecutor
    from spine_ref.base.files import atomic_write
    from spine_ref.studies.sweep import analyse, run_sweep, write_outputs

    t0 = time.perf_counter()
    SPEC, FIG = spec_path(args.spec), figure_path(args.spec)
    START, END = markers(args.spec)
    store = Path(args.store) if args.store else ROOT / "sweeps" / f"{args.spec}.sqlite"
    if args.analyse_only:
        run = stored_run(store, SPEC)
        workers, load0, load1 = None, os.getloadavg()[0], os.getloadavg()[0]
        computing = computing_runs(run)
    else:
        with DaskExecutor(scheduler=args.scheduler, n_workers=args.workers) as ex:
            workers = ex.n_workers
            load0 = os.getloadavg()[0]
            started = time.time()

            run = run_sweep(SPEC, store, ex,
                            on_load_sample=checkpointer(args.spec, store, started, workers))
            load1 = os.getloadavg()[0]
    analysis = analyse(run)
    out = write_outputs(run, ROOT / "sweeps" / run.spec.name)
    summary = json.loads((out / "sweep.json").read_text())
    el = [r["elapsed_s"] for r in run.rows.values() if r.get("elapsed_s")]
    by_verdict, by_cpu = {}, {}
    for r in run.rows.values():
        if r.get("elapsed_s"):
            by_verdict.setdefault(str(r.get("verdict")), []).append(float(r["elapsed_s"]))
        if r.get("cpu_s") is not None:
            by_cpu.setdefault(str(r.get("verdict")), []).append(float(r["cpu_s"]))
    summary.update({"workers": workers, "per_scenario_s": statistics.median(el) if el else None,
                    "worker_s_total": sum(el) if el else None,
                    "per_verdict_s": {k: {"n": len(v), "median": statistics.median(v),
                                          "max": max(v)} for k, v in by_verdict.items()},
                    "per_verdict_cpu_s": {k: {"n": len(v), "median": statistics.median(v),
                                              "max": max(v)} for k, v in by_cpu.items()},
                    "cpu_s_total": sum(sum(v) for v in by_cpu.values()) if by_cpu else None,
                    "load": f"{load0:.1f} at the start, {load1:.1f} at the end" + (
                        f", mean {run.load['mean']:.1f} and max {run.load['max']:.1f} over "
                        f"{run.load['samples']} samples every 15 s" if run.load else "")
                    + f" (1-min load average, {os.cpu_count()} cores)",
                    "script_wall_s": time.perf_counter() - t0,
                    **rows_span(run)})
    if run.computed == 0 and args.analyse_only and computing:
        # a nested prefix of a larger design's run (every row stored by another sweep): the
        # timing is that run's record and these rows' own span, not this (computing-free) call's
        summary.update({"computed_by": computing, "wall_s": summary["rows_span_s"],
                        "workers": computing[0].get("workers"),
                        "nice": computing[0].get("nice"), "load": computing[0].get("load")})
        (out / "sweep_computing_run.json").write_text(json.dumps(summary, indent=2))
    elif run.computed == 0:   # keep the timing of the run that computed the scenarios
        old = out / "sweep_computing_run.json"
        if old.exists():   # (a Sobol text names the computing run's counts: kept as they were)
            summary = json.loads(old.read_text())
            if run.spec.method != "sobol":
                summary = {**summary, "from_store": run.reused, "computed_now": 0}
    else:
        (out / "sweep_computing_run.json").write_text(json.dumps(summary, indent=2))
    (out / "sweep.json").write_text(json.dumps(summary, indent=2))
    FIG.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "indices.png", FIG)
    shutil.copyfile(out / "indices.csv", ROOT / "docs" / (
        "sensitivity_morris_indices.csv" if args.spec == "thesis_morris"
        else f"sensitivity_{args.spec}_indices.csv"))
    if "stable_equilibrium" in run.spec.outputs:
        from spine_ref.studies.sweep import plot_fractions
        if run.spec.method != "sobol":   # a Sobol design has no grid of values to count at
            plot_fractions(run, [o for o in FRACTIONS if o in run.spec.outputs],
                           stable_figure_path(args.spec))
        write_results_csv(run, results_path(args.spec))
        # the computing run's summary (wall time, worker times by verdict, load): what the text's
        # timing line says, for the benchmark table (docs/performance.md) and the doc test
        atomic_write(run_json_path(args.spec), lambda p: p.write_text(
            json.dumps(summary, indent=2, default=list), encoding="utf-8"))
    if run.spec.method == "sobol":   # what the paragraph on where the time goes reads
        write_starts_csv(run, starts_path(args.spec))
    text = (sobol_text if run.spec.method == "sobol" else generated_text)(run, analysis)
    doc = DOC.read_text(encoding="utf-8") if DOC.exists() else "# Sensitivity\n"
    if START not in doc:
        doc += f"\n{START}\n{END}\n"
    doc = re.sub(re.escape(START) + ".*?" + re.escape(END), lambda m: f"{START}\n{text}\n{END}",
                 doc, flags=re.S)
    DOC.write_text(doc, encoding="utf-8")
    print(f"wrote {DOC}, {FIG}; sweep wall {run.wall_s:.0f} s, {run.computed} computed")


if __name__ == "__main__":
    main()
