"""Issue 19 — the rough edges a new user hit (items 1, 6–11 of the issue; spine_ref's face).

Each test reproduces what the issue saw and asserts the fixed behaviour, so on the code before
the fix it fails (the failure it would show is noted in the docstring).
"""
import json
from pathlib import Path

import pytest

from spine_ref.cli import main

ROOT = Path(__file__).resolve().parent.parent


# ------------------------------------------------------------------- 1. reproduce --report-only
def test_reproduce_report_only_in_a_fresh_cache(tmp_path, capsys):
    """Item 1: in a fresh clone (no cache) `reproduce --report-only` ended in
    ``internal error (KeyError: 'optimum:{…}')``, exit 70. The help promises "(missing results:
    not computed)": every entry is reported not computed, nothing is judged, exit 0."""
    out = tmp_path / "repro"
    code = main(["reproduce", "--report-only", "--out", str(out)])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    doc = json.loads((out / "reproduction.json").read_text(encoding="utf-8"))
    n_rows = 19 + 2            # the published table's rows + the two note-derived claims
    assert len(doc["entries"]) == n_rows
    assert doc["summary"]["not_computed"] == n_rows
    assert all(e["spine_ref"] == "not computed" and e["within"] is None for e in doc["entries"])
    assert "21 entries not computed" in cap.out
    assert "not computed" in (out / "REPRODUCTION.md").read_text(encoding="utf-8")


def test_reproduce_report_only_uses_what_is_cached(tmp_path):
    """Item 1, partial cache: one optimum in the cache (the thesis's published q = 40 values,
    typed here: 35.07 W, 1583 N) is compared; the rest stays "not computed"."""
    from spine_ref import reproduce as R
    from spine_ref.readings import get_readings

    rd = get_readings("spec")
    out = tmp_path / "repro"
    key = R._job_key("optimum", {"case": "normal_58.1", "load_N": 200.0, "q": 40.0}, rd)
    R.Cache(out / "cache_spec.json").put(key, {"status": "optimal", "success": True,
                                                "power_W": 35.07, "muscle_force_N": 1583.0})
    doc = R.reproduce("spec", out, compute=False)
    by_id = {e["id"]: e for e in doc["entries"]}
    assert by_id["ch4_P_q40"]["within"] is True and by_id["ch4_F_q40"]["within"] is True
    assert by_id["ch4_P_q0.9"]["spine_ref"] == "not computed"
    assert by_id["ch4_trend"]["spine_ref"] == "not computed"      # needs all 12 gains
    assert doc["summary"]["not_computed"] == 21 - 2
