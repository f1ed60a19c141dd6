"""docs/optimisation.md's generated region "sqpwide" (issue 28: the project's SQP on the wide
screening's 1 001 points against SLSQP, tools/sqp_wide_check.py) says what the two per-point
result files and the run record hold: the SQP's results are the wide design's points, and the
verdict agreement, the confusion table, the power classes, the CPU sums, the re-run of the
disagreeing points and the side-by-side sample are recomputed here from the files (own code,
not the tool's), and the findings below the region are checked against them."""
from __future__ import annotations

import json
import re
import statistics
from collections import Counter
from pathlib import Path

import pytest

from doc_tables import csv_rows, generated_region, num, printed_close, table_after
from spine_ref.analysis.optimality import SAME_OPTIMUM_REL

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "optimisation.md"
SQP = ROOT / "docs" / "optimisation_sqp_wide_results.csv"
SLSQP = ROOT / "docs" / "sensitivity_wide_morris_1000_results.csv"
RECORD = ROOT / "docs" / "optimisation_sqp_wide.json"
#: numbers printed with 2 decimals or 2 significant digits ("1.8e-07"): within half a unit of
#: the last printed digit — 5e-2 relative covers both (0.005/0.10 for a two-decimal ratio ≥ 0.10)
PRINT_REL = 5e-2

pytestmark = pytest.mark.skipif(not SQP.exists(), reason="the SQP run's results are not committed")


@pytest.fixture(scope="module")
def data():
    return csv_rows(SQP), csv_rows(SLSQP), json.loads(RECORD.read_text(encoding="utf-8")), \
        generated_region(DOC, "sqpwide")


def _same(p, q):
    return abs(p - q) <= SAME_OPTIMUM_REL * abs(q)


def test_the_sqp_results_are_the_wide_designs_points(data):
    sqp, slsqp, _, _ = data
    cols = list(slsqp[0])
    factors = cols[1:cols.index("verdict")]                  # the 12 factors' columns
    assert len(factors) == 12 and list(sqp[0]) == cols
    assert len(sqp) == len(slsqp) == 1001
    for a, b in zip(sqp, slsqp):
        assert [a[k] for k in factors] == [b[k] for k in factors]


def test_verdict_agreement_and_the_confusion_table(data):
    sqp, slsqp, _, text = data
    agree = sum(a["verdict"] == b["verdict"] for a, b in zip(sqp, slsqp))
    assert f"agree at **{agree} of {len(sqp)}**" in text
    pairs = Counter((b["verdict"], a["verdict"]) for a, b in zip(sqp, slsqp))
    table = table_after(text, "**Verdicts**")
    for row in table:
        v = row["SLSQP \\ SQP"]
        for w, n in row.items():
            if w != "SLSQP \\ SQP":
                assert int(n) == pairs[(v, w)], (v, w)
    assert sum(int(n) for row in table for w, n in row.items() if w != "SLSQP \\ SQP") == len(sqp)


def test_power_classes(data):
    sqp, slsqp, _, text = data
    both = [(num(a["power_W"]), num(b["power_W"])) for a, b in zip(sqp, slsqp)
            if a["verdict"] == b["verdict"] == "stable"]
    same = [abs(p - q) / q for p, q in both if _same(p, q)]
    lower = sum(1 for p, q in both if not _same(p, q) and p < q)
    higher = sum(1 for p, q in both if not _same(p, q) and p > q)
    m = re.search(r"where both are stable \((\d+) points\): (\d+) agree .*?median \|ΔP\|/P "
                  r"(\S+), largest among those (\S+)\); the SQP's optimum is lower at (\d+), "
                  r"SLSQP's at (\d+)\.", text, re.S)
    assert m, text
    assert [int(m.group(i)) for i in (1, 2, 5, 6)] == [len(both), len(same), lower, higher]
    rels = [abs(p - q) / q for p, q in both]
    assert printed_close(m.group(3), statistics.median(rels), PRINT_REL, 0.0)
    assert printed_close(m.group(4), max(same), PRINT_REL, 0.0)


def test_the_power_class_tolerance_is_same_optimum_rel():
    """A near miss on each side of SAME_OPTIMUM_REL (1e-5 relative)."""
    import sys
    sys.path.insert(0, str(ROOT / "tools"))
    from sqp_wide_check import power_class
    assert power_class(100.0 * (1 + 0.9e-5), 100.0, SAME_OPTIMUM_REL) == "same"
    assert power_class(100.0 * (1 + 1.1e-5), 100.0, SAME_OPTIMUM_REL) == "slsqp_lower"
    assert power_class(100.0 * (1 - 1.1e-5), 100.0, SAME_OPTIMUM_REL) == "sqp_lower"


def test_cpu_sums_and_the_side_by_side_sample(data):
    sqp, slsqp, rec, text = data
    a, b = sum(num(r["cpu_s"]) for r in sqp), sum(num(r["cpu_s"]) for r in slsqp)
    m = re.search(r"SQP (\d+) s, SLSQP (\d+) s in all \(SQP/SLSQP (\S+)\)", text)
    assert m and abs(int(m.group(1)) - a) <= 0.5 and abs(int(m.group(2)) - b) <= 0.5
    assert printed_close(m.group(3), a / b, PRINT_REL, 0.0)
    ts = rec["timing_sample"]
    if ts:
        sa = sum(r["slsqp"]["cpu_s"] for r in ts)
        sb = sum(r["sqp"]["cpu_s"] for r in ts)
        m = re.search(r"SLSQP (\S+) s, SQP (\S+) s of CPU in all \(SQP/SLSQP (\S+)\); per point "
                      r"the ratio has median (\S+), range (\S+)–(\S+); the verdicts agree at "
                      r"(\d+) of (\d+)", text)
        assert m, text
        pr = [r["sqp"]["cpu_s"] / r["slsqp"]["cpu_s"] for r in ts]
        for g, v in zip(m.groups()[:6], (sa, sb, sb / sa, statistics.median(pr), min(pr),
                                         max(pr))):
            assert printed_close(g, v, PRINT_REL, 0.01), (g, v)
        same = sum(r["sqp"]["verdict"] == r["slsqp"]["verdict"] for r in ts)
        assert (int(m.group(7)), int(m.group(8))) == (same, len(ts))


def test_the_disagreeing_points_and_their_rerun(data):
    sqp, slsqp, rec, text = data
    dis = [i for i, (a, b) in enumerate(zip(sqp, slsqp))
           if a["verdict"] != b["verdict"]
           or (a["verdict"] == "stable" and not _same(num(a["power_W"]), num(b["power_W"])))]
    assert rec["disagreeing_points"] == dis
    rc = {int(k): v for k, v in rec["recheck"].items()}
    assert sorted(rc) == rec["rechecked"] == dis[:len(rc)]
    if not rc:
        return

    def holds(r, ref):
        return r["verdict"] == ref["verdict"] and (
            r["verdict"] != "stable" or _same(num(str(r["power_W"])), num(ref["power_W"])))
    slsqp_again = sum(holds(r, slsqp[i]) for i, r in rc.items())
    sqp_agrees = sum(r["verdict"] == sqp[i]["verdict"] and (
        r["verdict"] != "stable" or _same(num(sqp[i]["power_W"]), num(str(r["power_W"]))))
        for i, r in rc.items())
    assert (f"today's SLSQP repeats the stored SLSQP result at {slsqp_again} and agrees with "
            f"the SQP at {sqp_agrees}, of the {len(rc)}") in text


def test_the_findings(data):
    """The statements below the region: (1) side by side the SQP costs more than half of what
    SLSQP costs (no 2× gain, which would be 0.5) and is dearer
    than SLSQP at some sampled point; (2) among the points with different verdicts, those where
    the SQP found no optimum (optimisation_infeasible) and SLSQP did outnumber the reverse;
    (3) today's SLSQP repeats the stored result at every re-run point; (4) the default solver
    is SLSQP."""
    sqp, slsqp, rec, _ = data
    ts = rec["timing_sample"]
    ratio = sum(r["sqp"]["cpu_s"] for r in ts) / sum(r["slsqp"]["cpu_s"] for r in ts)
    assert ratio > 0.5 and max(r["sqp"]["cpu_s"] / r["slsqp"]["cpu_s"] for r in ts) > 1.0
    NO = "optimisation_infeasible"
    sqp_none = sum(a["verdict"] == NO != b["verdict"] for a, b in zip(sqp, slsqp))
    slsqp_none = sum(b["verdict"] == NO != a["verdict"] for a, b in zip(sqp, slsqp))
    assert sqp_none > slsqp_none
    rc = rec["recheck"]
    assert rc and all(r["verdict"] == slsqp[int(k)]["verdict"] for k, r in rc.items())
    from spine_ref.pipeline.scenario import Scenario
    assert Scenario().solver == "slsqp"


def test_a_missing_or_empty_store_is_a_one_line_error(tmp_path):
    """The tools' stored_run (sqp_wide_check, sensitivity_showcase --analyse-only) on a store
    that does not exist (which opening it would create) or holds no rows: one line naming the
    file and what to run, not a list of 'new fields' of design point 0."""
    import sys
    sys.path.insert(0, str(ROOT / "tools"))
    from sensitivity_showcase import stored_run
    from spine_ref.studies.sweepstore import SQLiteStore
    spec = ROOT / "tools" / "sweeps" / "wide_morris_1000_sqp.toml"
    missing = tmp_path / "missing.sqlite"
    with pytest.raises(SystemExit, match="missing.sqlite': no such results store"):
        stored_run(missing, spec)
    assert not missing.exists()
    SQLiteStore(tmp_path / "empty.sqlite")
    with pytest.raises(SystemExit, match="empty.sqlite': the results store holds no rows"):
        stored_run(tmp_path / "empty.sqlite", spec)


def test_the_sqp_runs_load_comes_from_its_sweep_json_when_recorded():
    """--sqp-run-load given wins; else sweep.json's load_1min (spine-ref sweep records it since
    issue 28); else the committed record's words (that SQP sweep predates the recording)."""
    from sqp_wide_check import sqp_run_load
    ld = {"mean": 2.04, "min": 1.0, "max": 3.96, "samples": 12, "cores": 2}
    assert sqp_run_load("told", {"load_1min": ld}) == "told"
    assert sqp_run_load(None, {"load_1min": ld}) == (
        "1-min load average mean 2.0, min 1.0 and max 4.0 over 12 samples (2 cores), recorded "
        "by spine-ref sweep")
    assert sqp_run_load(None, {}) == sqp_run_load(None, {"load_1min": None}) == \
        "load not recorded by spine-ref sweep"
