"""The project's SQP on the wide screening's 1 001 points against SLSQP (issue 28), into
docs/optimisation.md (between ``<!-- generated:sqpwide:start/end -->``).

The SQP run is the sweep tools/sweeps/wide_morris_1000_sqp.toml (the wide Morris design with
``solver = "sqp"``), run first with

    nice -n 5 spine-ref sweep tools/sweeps/wide_morris_1000_sqp.toml --workers 2 --out sweeps

(its store: sweeps/wide_morris_1000_sqp.sqlite). This script computes nothing of the design: it
reads that store, writes its per-point results to docs/optimisation_sqp_wide_results.csv (the
format of docs/sensitivity_wide_morris_1000_results.csv, the stored SLSQP run it is compared
with point by point), then re-runs with today's SLSQP only the points where the two disagree
(verdict, or power beyond SAME_OPTIMUM_REL), so that a disagreement is told apart from a change
of the code since the SLSQP run. The record goes to docs/optimisation_sqp_wide.json;
tests/test_sqp_wide_doc.py recomputes every number of the generated text from the two CSVs and
the record.

    PYTHONPATH=$PWD nice -n 5 python tools/sqp_wide_check.py [--store FILE] [--recheck 80]
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
from bench_issue10 import write_generated  # noqa: E402
from sensitivity_showcase import stored_run, write_results_csv  # noqa: E402

DOC = ROOT / "docs" / "optimisation.md"
SPEC = ROOT / "tools" / "sweeps" / "wide_morris_1000_sqp.toml"
SLSQP_CSV = ROOT / "docs" / "sensitivity_wide_morris_1000_results.csv"
SQP_CSV = ROOT / "docs" / "optimisation_sqp_wide_results.csv"
RECORD = ROOT / "docs" / "optimisation_sqp_wide.json"
START, END = "<!-- generated:sqpwide:start -->", "<!-- generated:sqpwide:end -->"


def read_rows(path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def fnum(s) -> float:
    return float("nan") if s in (None, "", "None") else float(s)


def power_class(p_sqp: float, p_slsqp: float, rel: float) -> str:
    """'same' where the two powers agree to ``rel`` relative (the optimal-set membership's
    SAME_OPTIMUM_REL), else which solver's optimum is lower."""
    d = (p_sqp - p_slsqp) / p_slsqp
    return "same" if abs(d) <= rel else ("sqp_lower" if d < 0 else "slsqp_lower")


def same_result(a: dict, b: dict, rel: float) -> bool:
    """Rows ``a`` and ``b`` (verdict, power_W) give the same result: the same verdict and, where
    stable, powers within ``rel`` relative of ``b``'s."""
    return a["verdict"] == b["verdict"] and (
        a["verdict"] != "stable" or power_class(fnum(a["power_W"]), fnum(b["power_W"]), rel)
        == "same")


def disagreements(sqp: list[dict], slsqp: list[dict], rel: float) -> list[int]:
    """Design points where the verdicts differ, or both are stable and the powers differ by more
    than ``rel`` relative."""
    return [int(a["point"]) for a, b in zip(sqp, slsqp) if not same_result(a, b, rel)]


def design_definitions() -> list[dict]:
    """The scenario definition of every design point of the SQP sweep (its spec's solver)."""
    from spine_ref.studies.sweep import SCENARIO, design_matrix, load_spec, point_definition
    sp = load_spec(SPEC)
    return [SCENARIO.canon(point_definition(sp, u)) for u in design_matrix(sp)]


def _solve(definition: dict, solver: str) -> dict:
    """(cpu_s, verdict, power_W) of ``definition`` run with ``solver``."""
    from spine_ref.studies.sweep import evaluate_scenario
    r = evaluate_scenario({**definition, "solver": solver})
    return {"cpu_s": r.get("cpu_s"), "verdict": r["verdict"],
            "power_W": r.get("scalars", {}).get("power_W")}


def recheck(defs: list[dict], points: list[int]) -> dict:
    """Today's SLSQP (the default solver) at the design points ``points``: {point: row}."""
    out = {}
    for i in points:
        out[i] = _solve(defs[i], "slsqp")
        print(json.dumps({"point": i, **out[i]}), flush=True)
    return out


def timing_sample(defs: list[dict], k: int) -> list[dict]:
    """Side by side in this process: ``k`` design points evenly spread over the design, each run
    with SLSQP and then with the SQP (thread CPU time of each, as the sweeps record it), so
    that the two solvers' costs are measured under the same load."""
    out = []
    for i in sorted({int(round(j * (len(defs) - 1) / max(k - 1, 1))) for j in range(k)}):
        out.append({"point": i, **{solver: _solve(defs[i], solver) for solver in ("slsqp", "sqp")}})
        print(json.dumps(out[-1]), flush=True)
    return out


def text(sqp, slsqp, rec) -> str:
    from tabulate import tabulate

    from spine_ref.analysis.optimality import SAME_OPTIMUM_REL as REL
    verdicts = sorted({r["verdict"] for r in sqp + slsqp})
    conf = [[v] + [sum(1 for a, b in zip(sqp, slsqp) if b["verdict"] == v and a["verdict"] == w)
                   for w in verdicts] for v in verdicts]
    agree = sum(a["verdict"] == b["verdict"] for a, b in zip(sqp, slsqp))
    both = [(fnum(a["power_W"]), fnum(b["power_W"])) for a, b in zip(sqp, slsqp)
            if a["verdict"] == b["verdict"] == "stable"]
    cls = [power_class(p, q, REL) for p, q in both]
    rels = [abs(p - q) / q for p, q in both]
    same_rels = [r for r, c in zip(rels, cls) if c == "same"]
    c_sqp = [fnum(r["cpu_s"]) for r in sqp]
    c_sl = [fnum(r["cpu_s"]) for r in slsqp]
    ratios = [a / b for a, b in zip(c_sqp, c_sl) if b > 0]
    lines = [
        f"SQP run: `{rec['sqp_run']['command']}`, code version `{rec['sqp_run']['code_version']}`, "
        f"finished {rec['sqp_run']['finished_at']}, {rec['sqp_run']['wall_s']:.0f} s of wall on "
        f"{rec['sqp_run']['workers']} local workers ({rec['sqp_run']['load']}). SLSQP run: the wide "
        f"screening's stored results (docs/sensitivity_wide_morris_1000_results.csv, code version "
        f"`{rec['slsqp_code_version']}`). Both: 5 seeded starts, the same 1 001 design points.", "",
        f"**Verdicts** agree at **{agree} of {len(sqp)}** points (rows: SLSQP's verdict; "
        "columns: the SQP's):", "",
        tabulate(conf, headers=["SLSQP \\ SQP"] + verdicts, tablefmt="github"), "",
        f"**Powers** where both are stable ({len(both)} points): {cls.count('same')} agree to "
        f"SAME_OPTIMUM_REL = {REL:g} relative (median |ΔP|/P {statistics.median(rels):.1e}, "
        f"largest among those {max(same_rels, default=0.0):.1e}); "
        f"the SQP's optimum is lower at {cls.count('sqp_lower')}, SLSQP's at "
        f"{cls.count('slsqp_lower')}.", "",
        f"**CPU** (each point's thread time, as the sweeps record it): SQP {sum(c_sqp):.0f} s, "
        f"SLSQP {sum(c_sl):.0f} s in all (SQP/SLSQP {sum(c_sqp) / sum(c_sl):.2f}); per point the "
        f"SQP/SLSQP ratio has median {statistics.median(ratios):.2f} (quartiles "
        f"{statistics.quantiles(ratios, n=4)[0]:.2f}, {statistics.quantiles(ratios, n=4)[2]:.2f}). "
        "The two runs were at different times and loads (CPU time on this shared 2-core machine "
        "grows with the load), so these sums are indicative only; the side-by-side sample below "
        "is the measurement.", ""]
    ts = rec["timing_sample"]
    if ts:
        a = sum(r["slsqp"]["cpu_s"] for r in ts)
        b = sum(r["sqp"]["cpu_s"] for r in ts)
        pr = [r["sqp"]["cpu_s"] / r["slsqp"]["cpu_s"] for r in ts]
        same = sum(r["sqp"]["verdict"] == r["slsqp"]["verdict"] for r in ts)
        lines += [f"**Side by side** ({len(ts)} design points evenly spread over the design, each "
                  f"run with SLSQP and then the SQP in one process, load {rec['timing_load']}): "
                  f"SLSQP {a:.1f} s, SQP {b:.1f} s of CPU in all (SQP/SLSQP {b / a:.2f}); per point "
                  f"the ratio has median {statistics.median(pr):.2f}, range {min(pr):.2f}–"
                  f"{max(pr):.2f}; the verdicts agree at {same} of {len(ts)}.", ""]
    rc = rec["recheck"]
    if rc:
        same_now = sum(same_result(r, slsqp[int(k)], REL) for k, r in rc.items())
        sqp_eq_now = sum(same_result(sqp[int(k)], r, REL) for k, r in rc.items())
        lines += [f"**The {len(rc)} points that disagree, re-run with today's SLSQP**: today's "
                  f"SLSQP repeats the stored SLSQP result at {same_now} and agrees with the SQP "
                  f"at {sqp_eq_now}, of the {len(rc)}.",
                  ""]
    return "\n".join(lines)


def sqp_run_load(given, swept: dict) -> str:
    """The SQP sweep's load for the record: ``given`` (--sqp-run-load) if any, else the
    ``load_1min`` summary spine-ref sweep writes into its sweep.json (sweeps since issue 28),
    else that it was not recorded (the SQP sweep of the committed record predates it)."""
    if given is not None:
        return given
    ld = swept.get("load_1min")
    if ld:
        return (f"1-min load average mean {ld['mean']:.1f}, min {ld['min']:.1f} and max "
                f"{ld['max']:.1f} over {ld['samples']} samples ({ld['cores']} cores), recorded "
                "by spine-ref sweep")
    return "load not recorded by spine-ref sweep"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", default=str(ROOT / "sweeps" / "wide_morris_1000_sqp.sqlite"))
    ap.add_argument("--recheck", type=int, default=80,
                    help="at most this many disagreeing points re-run with today's SLSQP")
    ap.add_argument("--sqp-run-load", default=None,
                    help="what is known of the machine's load during the SQP sweep (default: "
                         "the load_1min its sweep.json records, where it does)")
    ap.add_argument("--from-record", action="store_true",
                    help="compute nothing and read no store: the text from the committed results "
                         "CSV and the record's re-run points and side-by-side sample (e.g. after "
                         "a change of the text)")
    ap.add_argument("--timing-sample", type=int, default=30,
                    help="design points run with both solvers side by side (0: none)")
    args = ap.parse_args(argv)
    from spine_ref.analysis.optimality import SAME_OPTIMUM_REL
    from spine_ref.base.files import atomic_write
    from spine_ref.studies.sweepstore import code_version

    if not args.from_record:
        run = stored_run(Path(args.store), SPEC)
        write_results_csv(run, SQP_CSV)
    sqp, slsqp = read_rows(SQP_CSV), read_rows(SLSQP_CSV)
    if [r["point"] for r in sqp] != [r["point"] for r in slsqp]:
        sys.exit("the SQP and SLSQP results are not the same design points")
    pts = disagreements(sqp, slsqp, SAME_OPTIMUM_REL)
    if args.from_record:
        rec = json.loads(RECORD.read_text(encoding="utf-8"))
        if rec["disagreeing_points"] != pts:
            sys.exit(f"{RECORD}: its disagreeing points are not the results' — run without "
                     "--from-record")
        write_generated(DOC, START, END, text(sqp, slsqp, rec))
        print(f"wrote {DOC} from {RECORD}")
        return 0
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    defs = design_definitions()
    rc = recheck(defs, pts[:args.recheck])
    tl0 = os.getloadavg()[0]
    ts = timing_sample(defs, args.timing_sample) if args.timing_sample else []
    tl1 = os.getloadavg()[0]
    sj = Path(args.store).parent / run.spec.name / "sweep.json"   # spine-ref sweep's summary
    swept = json.loads(sj.read_text()) if sj.exists() else {}
    rec = {"sqp_run": {"command": "spine-ref sweep tools/sweeps/wide_morris_1000_sqp.toml "
                                  "--workers 2", "code_version": run.version,
                       "wall_s": swept.get("wall_s"), "workers": 2,
                       "finished_at": max(r["finished_at"] for r in run.rows.values()),
                       "load": sqp_run_load(args.sqp_run_load, swept)},
           "slsqp_code_version": json.loads((ROOT / "docs" / "sensitivity_wide_morris_1000_run.json")
                                            .read_text()).get("code_version"),
           "disagreeing_points": pts, "rechecked": pts[:args.recheck],
           "recheck": {str(k): v for k, v in rc.items()},
           "recheck_code_version": code_version(), "recheck_wall_s": time.perf_counter() - t0,
           "recheck_load_before": load0, "timing_sample": ts,
           "timing_load": f"1-min load average {tl0:.1f} before, {tl1:.1f} after"}
    atomic_write(RECORD, lambda p: p.write_text(json.dumps(rec, indent=2), encoding="utf-8"))
    write_generated(DOC, START, END, text(sqp, slsqp, rec))
    print(f"wrote {SQP_CSV}, {RECORD}, {DOC}")


if __name__ == "__main__":
    sys.exit(main())
