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
