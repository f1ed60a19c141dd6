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


# ------------------------------------------------------------------- 6. sweeps
@pytest.mark.parametrize("design, key", [
    ("", r"parameter 'design'.*missing.*\[design\]"),            # no table at all
    ("[design]\n", r"parameter 'design'.*missing"),              # the empty table
    ('[design]\nn = 5\n', r"parameter 'design\.method'.*missing"),
    ('[design]\nmethod = "morris"\n', r"parameter 'design\.n'.*missing.*trajectories"),
    ('[design]\nmethod = "sobol"\nseed = 1\n', r"parameter 'design\.n'.*missing"),
    ('[design]\nmethod = "grid"\n', r"parameter 'design\.levels'.*missing"),
])
def test_sweep_design_without_its_size_is_refused(tmp_path, capsys, design, key):
    """Item 6: an empty ``[design]`` exited 0 after silently running Morris with n = 10. Now a
    missing method / size key is one error naming the file and the key, exit 2, nothing
    written."""
    import re
    spec = tmp_path / "s.toml"
    spec.write_text('name = "s"\n' + design + '[factors]\nq = [15.0, 25.0]\n', encoding="utf-8")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--serial", "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert str(spec) in err and re.search(key, err), err
    assert not out.exists()


def test_sweep_grid_of_categorical_factors_needs_no_levels_and_defaults_are_said(tmp_path):
    """A grid over levels only has its size from the levels; a Morris design's unstated levels and
    seed are used and said (the design line marks them '(default)')."""
    from spine_ref.sweep import design_matrix, load_spec
    sp = load_spec({"design": {"method": "grid"},
                    "factors": {"readings.load_kind": {"levels": ["dead", "follower"]}}})
    assert len(design_matrix(sp)) == 2
    sp = load_spec({"design": {"method": "morris", "n": 3},
                    "factors": {"q": [1.0, 2.0], "b": [1.0, 2.0]}})
    line = sp.describe(len(design_matrix(sp)))
    assert "levels = 4 (default)" in line and "seed = 0 (default)" in line
    assert "→ 9 design points" in line      # 3 trajectories × (2 factors + 1)


def test_sweep_typo_in_a_scenario_field_leaves_no_store(tmp_path, capsys):
    """Item 6: a typo'd scenario field exited 2 but left ``<out>/<name>.sqlite`` behind. Every
    design point is checked before the store is created."""
    spec = tmp_path / "typo.toml"
    spec.write_text('name = "typo"\n[base]\nsimulat = false\n[design]\nmethod = "grid"\n'
                    'levels = 2\n[factors]\nq = [15.0, 25.0]\n', encoding="utf-8")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--serial", "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "simulat" in err and "typo.toml" in err
    assert not (out / "typo.sqlite").exists() and not out.exists()


# ------------------------------------------------------------------- 8. candidates
@pytest.mark.parametrize("module", ["candidates.vectorised", "candidates.franklin_legacy"])
def test_candidate_on_a_partial_export_is_one_line(tmp_path, module):
    """Item 8: ``python -m candidates.vectorised EXPORT OUT`` on a partial export (here: task 4.1
    only) was a raw FileNotFoundError traceback. Now one line naming the missing file, exit 2,
    nothing written."""
    import os
    import subprocess
    import sys

    from spine_ref import oracle
    exp = tmp_path / "export"
    oracle.export(exp, only=["4.1"], formats=("json",), progress=lambda m: None)
    out = tmp_path / "cand"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", module, str(exp), str(out)], capture_output=True,
                       text=True, cwd=ROOT, env=env, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "task_5_1.json" in p.stderr and "is missing" in p.stderr
    assert not out.exists()


# ------------------------------------------------------------------- 9. output folders
def test_rerun_says_it_replaces_and_no_simulation_is_in_the_name(tmp_path, capsys):
    """Item 9: a rerun with the same inputs replaced ``<label>_<hash>/`` without a word, and runs
    with and without ``--no-simulation`` had names differing only by the hash."""
    from dataclasses import replace

    from spine_ref.spine_main import Scenario
    args = ["run", "--no-simulation", "--no-spread", "--starts", "1", "--no-plots",
            "--out", str(tmp_path)]
    assert main(args) == 0
    first = capsys.readouterr().out
    assert "replaced" not in first
    assert main(args) == 0
    second = capsys.readouterr().out.splitlines()[-1]
    folders = [p.name for p in tmp_path.iterdir()]
    assert len(folders) == 1 and "_nosim_" in folders[0]
    assert second == (f"results in {tmp_path / folders[0]} "
                      "(replaced the earlier results of the same inputs)")
    sc = Scenario()
    assert "nosim" not in sc.label and replace(sc, simulate=False).label == sc.label + "_nosim"
