"""A nested Sobol prefix analysed from a larger design's store (tools/sensitivity_showcase.py,
issue 28): the computing run's checkpoint counts only its own rows and records its niceness, and
the analysis of a prefix takes its timing from the run that stored every one of its rows — or
stops, naming the missing checkpoint, instead of printing a wall time of 0 s."""
from __future__ import annotations

import json
import os
import sqlite3
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
import sensitivity_showcase as tool  # noqa: E402


def _store(path, sweeps):
    with sqlite3.connect(path) as con:
        con.execute("CREATE TABLE results (key TEXT PRIMARY KEY, sweep TEXT)")
        con.executemany("INSERT INTO results VALUES (?, ?)",
                        [(f"k{i}", s) for i, s in enumerate(sweeps)])
    return path


def test_the_checkpoint_counts_its_own_rows_and_records_the_niceness(tmp_path, monkeypatch):
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    store = _store(tmp_path / "s.sqlite", ["big"] * 5 + ["other"] * 2)
    started = time.time() - 120.0
    tool.write_progress("big", store, started, 2, [1.0, 3.0, 2.0])
    rec = json.loads((tmp_path / "sweeps" / "big" / "progress.json").read_text(encoding="utf-8"))
    assert rec["stored_rows_of_this_sweep"] == 5          # not the other sweep's 2
    assert rec["workers"] == 2 and rec["nice"] == os.nice(0)
    assert 119.0 <= rec["wall_s"] <= 180.0
    assert rec["load"].startswith("mean 2.0, min 1.0 and max 3.0 over 3 samples")


def test_a_resumed_run_keeps_the_earlier_segments(tmp_path, monkeypatch):
    """A run resumed from the store adds a segment: wall time and load over both runs (weighted
    by their samples), the first run's start; its own later checkpoints replace, not add, its
    segment; a checkpoint written before segments existed becomes the first segment."""
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    store = _store(tmp_path / "s.sqlite", ["big"] * 3)
    t1 = time.time() - 1000.0
    tool.write_progress("big", store, t1, 2, [1.0, 1.0])          # run 1: 2 samples at 1.0
    t2 = time.time() - 100.0
    tool.write_progress("big", store, t2, 2, [4.0])               # run 2 (resumed)
    tool.write_progress("big", store, t2, 2, [4.0, 4.0, 4.0, 4.0])   # run 2, a minute later
    rec = json.loads((tmp_path / "sweeps" / "big" / "progress.json").read_text(encoding="utf-8"))
    assert len(rec["segments"]) == 2
    assert rec["started_at"] == time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(t1))
    assert 1099.0 <= rec["wall_s"] <= 1200.0
    assert rec["load"].startswith("mean 3.0, min 1.0 and max 4.0 over 6 samples")   # (2 + 16) / 6
    assert rec["load"].endswith("in 2 runs resumed from one another")
    # a one-run checkpoint of before (no segments): kept as the first segment
    (tmp_path / "sweeps" / "old").mkdir()
    (tmp_path / "sweeps" / "old" / "progress.json").write_text(json.dumps(
        {"sweep": "old", "started_at": "2026-12-25 02:10 UTC", "wall_s": 500.0, "workers": 2,
         "nice": 19, "load": "mean 2.0, min 1.8 and max 2.2 over 4 samples every 15 s (…)"}),
        encoding="utf-8")
    tool.write_progress("old", store, time.time() - 10.0, 2, [2.0])
    rec = json.loads((tmp_path / "sweeps" / "old" / "progress.json").read_text(encoding="utf-8"))
    assert rec["started_at"] == "2026-12-25 02:10 UTC" and len(rec["segments"]) == 2
    assert 509.0 <= rec["wall_s"] <= 520.0
    assert rec["load"].startswith("mean 2.0, min 1.8 and max 2.2 over 5 samples")


def _run(name, sweeps):
    return SimpleNamespace(spec=SimpleNamespace(name=name),
                           rows={f"k{i}": {"sweep": s} for i, s in enumerate(sweeps)})


def test_a_prefix_takes_the_timing_of_the_run_that_stored_its_rows(tmp_path, monkeypatch):
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    (tmp_path / "sweeps" / "big").mkdir(parents=True)
    (tmp_path / "sweeps" / "big" / "progress.json").write_text(
        json.dumps({"sweep": "big", "workers": 2, "nice": 19}), encoding="utf-8")
    got = tool.computing_runs(_run("small", ["big"] * 4))
    assert got == [{"sweep": "big", "workers": 2, "nice": 19, "rows_in_this_design": 4}]
    # a design with rows of its own is its own computing run: no borrowed timing
    assert tool.computing_runs(_run("small", ["big"] * 3 + ["small"])) == []


def test_a_prefix_whose_computing_run_left_no_checkpoint_stops(tmp_path, monkeypatch):
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    with pytest.raises(SystemExit, match=r"stored by the sweep big, which left no checkpoint "
                                         r".*progress\.json"):
        tool.computing_runs(_run("small", ["big"] * 4))


def test_a_prefix_whose_rows_two_sweeps_stored_stops(tmp_path, monkeypatch):
    """The text names one computing run: rows of two (both with a checkpoint) are refused, with
    both names, rather than timed as the first one's; one sweep's rows are not."""
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    for n in ("big", "other"):
        (tmp_path / "sweeps" / n).mkdir(parents=True)
        (tmp_path / "sweeps" / n / "progress.json").write_text(
            json.dumps({"sweep": n, "workers": 2, "nice": 19}), encoding="utf-8")
    with pytest.raises(SystemExit, match=r"stored by 2 sweeps \(big, other\)"):
        tool.computing_runs(_run("small", ["big"] * 3 + ["other"]))
    assert len(tool.computing_runs(_run("small", ["other"] * 4))) == 1


def test_the_computing_run_checkpoints_at_every_fourth_load_sample(tmp_path, monkeypatch):
    """checkpointer: run_sweep's load samples come 15 s apart, a checkpoint every 4th (a
    minute): none after 3 samples, one after 4 (with all 4), none at 5, the next at 8."""
    monkeypatch.setattr(tool, "ROOT", tmp_path)
    store = _store(tmp_path / "s.sqlite", ["big"] * 3)
    cp = tool.checkpointer("big", store, time.time(), 2)
    path = tmp_path / "sweeps" / "big" / "progress.json"
    samples = []
    written = []
    for x in range(1, 9):
        samples.append(float(x))
        before = path.read_text(encoding="utf-8") if path.exists() else None
        cp(list(samples))
        written.append(path.exists() and path.read_text(encoding="utf-8") != before)
    assert written == [False, False, False, True, False, False, False, True]
    assert json.loads(path.read_text(encoding="utf-8"))["load"].startswith(
        "mean 4.5, min 1.0 and max 8.0 over 8 samples")


def test_where_the_time_goes_says_nothing_without_a_converged_start(tmp_path):
    """starts_text on a record whose starts all failed, or that has no start, or whose starts
    ran another solver, gives no paragraph (rather than a division by zero or a wrong label);
    one converged start gives one."""
    head = "point,elapsed_s,method,start,exit_status,iterations,time_s,feasible,power_W\n"
    cases = {"failed": "0,1.0,SLSQP,0,8,20,0.5,0,\n", "none": "0,1.0,,,,,,,\n",
             "sqp": "0,1.0,SQP,0,0,20,0.5,1,30.0\n", "one": "0,1.0,SLSQP,0,0,20,0.5,1,30.0\n",
             "two": "0,1.0,SLSQP,0,0,20,0.5,1,30.00031\n0,1.0,SLSQP,1,0,20,0.25,1,30.0\n",
             "within": "0,1.0,SLSQP,0,0,20,0.5,1,30.00029\n0,1.0,SLSQP,1,0,20,0.25,1,30.0\n"}
    got = {}
    for k, body in cases.items():
        (tmp_path / f"{k}.csv").write_text(head + body, encoding="utf-8")
        got[k] = tool.starts_text(tmp_path / f"{k}.csv")
    assert got["failed"] == got["none"] == got["sqp"] == []
    assert "take 50 % of the scenarios' wall time" in got["one"][0]
    # one start of one: it is the best, and one start costs what all do; of two, the first is
    # 1.03e-5 relative above the best (just beyond SAME_OPTIMUM_REL): not counted; one start
    # would cost 1 / (1 − 0.75 + 0.5) = 1.33× less
    assert "at 100 % of the 1 scenarios with a feasible start" in got["one"][0]
    assert "would cost 1.0× less" in got["one"][0]
    assert "at 0 % of the 1 scenarios" in got["two"][0] and "1.3× less" in got["two"][0]
    assert "at 100 % of the 1 scenarios" in got["within"][0]      # 0.97e-5 above: the same


def test_the_switch_to_a_larger_prefix_changes_only_the_name_n_and_links(tmp_path):
    """tools/sobol_switch.py's spec and doc edits on the committed files: the new spec is the
    current one with name and n changed (same factors, base, outputs, seed), its comment's
    count right; the doc's markers and figure links move, nothing else; a doc whose marker is
    not there once is refused."""
    import re

    import sobol_switch as sw
    from spine_ref.studies.sweep import load_spec
    text = sw.DOC.read_text(encoding="utf-8")
    n = sw.current_n(text)
    old = (sw.SWEEPS / f"wide_sobol_{n}.toml").read_text(encoding="utf-8")
    new = sw.spec_text(old, n, 2 * n)
    (tmp_path / f"wide_sobol_{2 * n}.toml").write_text(new, encoding="utf-8")
    a, b = load_spec(sw.SWEEPS / f"wide_sobol_{n}.toml"), load_spec(tmp_path / f"wide_sobol_{2 * n}.toml")
    assert (b.name, b.n) == (f"wide_sobol_{2 * n}", 2 * n)
    assert (a.factors, a.base, a.outputs, a.seed, a.method, a.calc_second_order) == (
        b.factors, b.base, b.outputs, b.seed, b.method, b.calc_second_order)
    assert f"{2 * n} × (12 + 2) = {b.n_points:,} scenarios".replace(",", " ") in new
    assert len([ln for ln in old.splitlines() if ln not in new.splitlines()]) == 2
    moved = sw.doc_text(text, n, 2 * n, b.n_points)
    assert sw.current_n(moved) == 2 * n and f"N = {2 * n} (" in moved
    for fig in ("", "_convergence"):
        assert f"](figures/sensitivity_wide_sobol_{2 * n}{fig}.png)" in moved.split(
            f"<!-- generated:wide_sobol_{2 * n}:start -->")[0]       # above the region
    # the rest of the doc is the same
    strip = re.compile(r"wide_sobol_\d+|N = \d+ \([\d ,]+ points\)")
    assert strip.sub("", moved) == strip.sub("", text)
    with pytest.raises(SystemExit, match="is not there exactly once"):
        sw.doc_text(text.replace(f"generated:wide_sobol_{n}:end", ""), n, 2 * n, b.n_points)


@pytest.mark.parametrize("second", [False, True])
def test_the_tau_m_figure_takes_the_a_and_b_rows(second):
    """ab_rows picks, per base sample, A and B of a Saltelli design: every AB_i row (the next
    k rows after A) is A with factor i taken from B, with or without the second-order rows."""
    import numpy as np
    from spine_ref.studies.sweep import design_matrix, load_spec
    sp = load_spec({"name": "t", "outputs": ["y"], "design": {
        "method": "sobol", "n": 4, "seed": 1, "calc_second_order": second},
        "factors": {"a": [0.0, 1.0], "b": [0.0, 2.0], "c": [5.0, 6.0]}})
    X = design_matrix(sp)
    rows = tool.ab_rows(sp, len(X))
    A, B = X[rows[:4]], X[rows[4:]]
    k, step = 3, 8 if second else 5
    for j in range(4):
        for i in range(k):
            ab = X[j * step + 1 + i]
            want = A[j].copy()
            want[i] = B[j][i]
            assert np.array_equal(ab, want), (j, i)
    assert len(rows) == 8 and not np.array_equal(A, B)
