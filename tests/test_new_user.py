"""What a new user trips on (issue 29): one test (or a few) per item, each failing on the
behaviour before the issue. Cheap: no optimisation unless the item is about a run."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from spine_ref.cli import main
from spine_ref.pipeline.scenario import PLAUSIBLE, THESIS_RANGES, Scenario

ROOT = Path(__file__).resolve().parent.parent


# ------------------------------------------------------------------- item 5: silent input
@pytest.mark.parametrize("extra", [["--load", "300", "--q", "5"], ["--q", "20"], ["--no-spread"],
                                   ["--case", "normal_58.1"]])
def test_run_refuses_options_beside_a_scenario_file(tmp_path, capsys, extra):
    """``run --scenario sc.json --load 300 --q 5`` ran the file's scenario and ignored both flags.
    Decision: refused, one line naming the options (also when typed equal to the default: the
    user meant something by typing it), before anything is computed."""
    sc = tmp_path / "sc.json"
    sc.write_text(json.dumps(Scenario(simulate=False).to_dict()))
    code = main(["run", "--scenario", str(sc), *extra, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    for opt in extra:
        if opt.startswith("--"):
            assert opt in err
    assert "--scenario" in err and not (tmp_path / "out").exists()


def test_run_options_not_typed_are_not_reported_as_given():
    """The judge can fail the other way: a plain ``run`` has no option "given" besides what was
    typed (the defaults are filled after the check)."""
    from spine_ref.cli import _fill_run_defaults, _run_options_given, build_parser
    args = build_parser().parse_args(["run", "--time", "2"])
    assert _run_options_given(args) == ["--time"]
    _fill_run_defaults(args)
    assert (args.q, args.b, args.Gp, args.Gd, args.starts, args.case, args.readings) == \
        (20.0, 2.0, 10.0, 0.0, 5, "normal_58.1", "spec")


@pytest.mark.parametrize("field,value,warned", [
    ("Gd", 50.0, True), ("Gd", 1e-3, True), ("Gd", 0.0, False),      # thesis: Gd = 0 throughout
    ("q", 201.0, True), ("q", 200.0, False), ("q", 40.0, False),     # 5 × 40
    ("load_N", 1001.0, True), ("load_N", 1000.0, False),             # 5 × 200 N
    ("Gp", 50.1, True), ("Gp", 50.0, False), ("b", 10.1, True), ("b", 10.0, False)])
def test_plausibility_warning_at_five_times_the_thesis_range(field, value, warned):
    """``--Gd 50`` ran without the promised warning (limits were Gd 100, q 1000). The limits are
    now 5 × the top of the thesis's ranges (docs/model.md §11, typed here: load 200 N, q 40,
    b 2, Gp 10, Gd 0), with a near miss on each side."""
    top = {"load_N": 200.0, "q": 40.0, "b": 2.0, "Gp": 10.0, "Gd": 0.0}
    assert {n: hi for n, (_, hi) in THESIS_RANGES.items()} == top
    assert PLAUSIBLE == {n: 5 * v for n, v in top.items()}
    w = Scenario(**{field: value}).warnings
    assert bool(w) == warned, w
    if warned:
        assert w[0].startswith(f"{field} = {value:g} is far outside the thesis's range")


def test_run_prints_the_gd_warning(tmp_path, capsys, monkeypatch):
    """The warning reaches the user's terminal (stand-in pipeline: the face only)."""
    import spine_ref.pipeline.spine_main as sm

    class Stop(Exception):
        pass

    def stand_in(sc, progress=None):
        raise Stop
    monkeypatch.setattr(sm, "run_scenario", stand_in)
    main(["run", "--Gd", "50", "--out", str(tmp_path)])   # Stop: reported as an internal error
    assert "spine-ref: warning: Gd = 50 is far outside" in capsys.readouterr().err


@pytest.mark.parametrize("argv,opt", [(["reproduce", "--jobs", "0"], "--jobs"),
                                      (["sweep", "x.toml", "--workers", "0"], "--workers"),
                                      (["reproduce", "--jobs", "-3"], "--jobs")])
def test_zero_jobs_or_workers_refused_in_one_line(capsys, argv, opt):
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and len(err.strip().splitlines()) == 1
    assert f"argument {opt}: must be at least 1" in err


# ------------------------------------------------------------------- item 3: Ctrl-C
_SWEEP_CHILD = '''
import sys
from spine_ref.studies import sweep


def slow(d):
    import time
    time.sleep(d["sleep"])
    return {"status": "ok", "verdict": "ok", "scalars": {"y": d["x"] ** 2}, "result": {}}


if __name__ == "__main__":   # (the workers' spawn imports this file again)
    sweep.evaluator_of = lambda spec: sweep.Evaluator("slow", slow)   # cheap points
    sweep.check_outputs = lambda spec: None                            # whose output is "y"
    from spine_ref.cli import main
    sys.exit(main(sys.argv[1:]))
'''


def _stored(db) -> int:
    import sqlite3
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db) as c:
            return c.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.OperationalError:    # the table not created yet
        return 0


@pytest.mark.slow   # a local Dask cluster's start: 5 s quiet, 40 s at load 14 (measured)
def test_ctrl_c_to_the_process_group_stops_a_dask_sweep_at_once_and_it_resumes(tmp_path):
    """Ctrl-C in a terminal sends SIGINT to the whole process group: the workers died with
    tracebacks and the driver waited 2–4 minutes for their tasks. Now the workers ignore it, the
    driver cancels what is in flight and exits 130 with one line; the store resumes (the points
    finished before the interrupt are not computed again). 60 s is the hang guard (the exit took
    7.5 s at load 14, bounded by executor.CLOSE_TIMEOUT_S; before the fix: no exit in 60 s),
    not a timing claim."""
    import os
    import signal
    import subprocess
    import sys
    import time
    child = tmp_path / "child.py"
    child.write_text(_SWEEP_CHILD)
    spec = tmp_path / "count.toml"
    spec.write_text('name = "count"\noutputs = ["y"]\n[base]\nsleep = 1.0\n'
                    '[design]\nmethod = "grid"\nlevels = 12\n[factors]\nx = [0.0, 11.0]\n')
    db = tmp_path / "out" / "count.sqlite"
    argv = [sys.executable, str(child), "sweep", str(spec), "--workers", "2", "--no-plots",
            "--out", str(tmp_path / "out")]
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    pr = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, start_new_session=True)     # its own process group
    t0 = time.time()
    while _stored(db) < 2 and time.time() - t0 < 120 and pr.poll() is None:
        time.sleep(0.2)
    assert pr.poll() is None and _stored(db) >= 2, "the sweep did not start"
    os.killpg(pr.pid, signal.SIGINT)                            # what a terminal does
    try:
        out, err = pr.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(pr.pid, signal.SIGKILL)
        pr.communicate()
        pytest.fail("the sweep hung after Ctrl-C")
    assert pr.returncode == 130, out + err
    assert "interrupted: finished points are in" in out
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    n1 = _stored(db)
    assert 2 <= n1 < 12
    # resumed in this process (--serial: the store's key is the point, the evaluator and the
    # code version, not the executor), sparing a second cluster start
    again = subprocess.run(argv + ["--serial"], env=env, capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{12 - n1} computed, {n1} from the store" in again.stdout


def _interrupted_export(monkeypatch, n_files=3):
    from spine_ref.harness import oracle

    def stand_in(d, only=None, progress=None):
        (Path(d) / "outputs").mkdir(parents=True, exist_ok=True)
        for i in range(n_files):
            (Path(d) / "outputs" / f"task_{i}.npz").write_bytes(b"x")
        raise KeyboardInterrupt
    monkeypatch.setattr(oracle, "export", stand_in)


def test_ctrl_c_in_oracle_export_leaves_no_half_written_folder(tmp_path, capsys, monkeypatch):
    """Ctrl-C in ``oracle export E`` left 196 files without schema.json/manifest.json and said
    "no partial results folder was left". Now the export is built in a temporary sibling: E does
    not exist afterwards, nor does any sibling, and the message says so."""
    _interrupted_export(monkeypatch)
    code = main(["oracle", "export", str(tmp_path / "E")])
    err = capsys.readouterr().err
    assert code == 130 and "nothing was written to" in err, err
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_in_oracle_export_into_a_used_folder_says_what_was_left(tmp_path, capsys,
                                                                      monkeypatch):
    """A folder holding the user's own files is not replaced: the export goes in place, and an
    interrupt says precisely how many files of an incomplete export were left there."""
    (tmp_path / "E").mkdir()
    (tmp_path / "E" / "mine.txt").write_text("keep")
    _interrupted_export(monkeypatch, n_files=5)
    code = main(["oracle", "export", str(tmp_path / "E")])
    err = capsys.readouterr().err
    assert code == 130 and "5 new files of an incomplete export" in err, err
    assert (tmp_path / "E" / "mine.txt").read_text() == "keep"


def test_completed_export_replaces_an_earlier_export(tmp_path, capsys, monkeypatch):
    from spine_ref.harness import oracle

    def stand_in(d, only=None, progress=None):
        (Path(d) / "manifest.json").write_text("{}")
        return Path(d)
    monkeypatch.setattr(oracle, "export", stand_in)
    (tmp_path / "E").mkdir()
    (tmp_path / "E" / "manifest.json").write_text("old")
    (tmp_path / "E" / "stale.npz").write_bytes(b"x")
    assert main(["oracle", "export", str(tmp_path / "E")]) == 0
    assert sorted(p.name for p in (tmp_path / "E").iterdir()) == ["manifest.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["E"]


# ------------------------------------------------------------------- item 6: verdict vs time
def _decay_onto_a_floor(t_end, fall=1e3, period=0.7):
    """D decaying ×``fall`` onto a floor 1 with a small oscillation: the shape of the thesis
    scenario's D over 120 s (fell ~1700-fold, then level)."""
    import numpy as np
    t = np.linspace(0.0, t_end, 20001)
    rate = np.log(fall) / 10.0              # the fall happens within the first 10 s
    return t, fall * np.exp(-rate * t) * (1 + 0.3 * np.sin(2 * np.pi * t / period)) ** 2 + 1.0


def test_a_long_run_that_decays_onto_a_floor_is_approaching():
    """``run --time 120`` gave simulation_inconclusive ("change ×0.000576, r² = 0.411") although
    D fell ~1700-fold; over 5 s the same scenario said "approaching"."""
    from spine_ref.analysis.stability_metrics import APPROACHING, stability_trend
    t, D = _decay_onto_a_floor(120.0)
    v = stability_trend(t, D)
    assert v.r2 < 0.5                          # the premise: the old rule could not say it
    assert v.verdict == APPROACHING, v.message
    t5, D5 = _decay_onto_a_floor(5.0)
    assert stability_trend(t5, D5).verdict == APPROACHING


def test_the_floor_rule_has_near_misses():
    """A fall just short of tenfold with a low r² stays inconclusive, just beyond it is
    approaching (measured envelope ratios 0.108 and 0.0998), and a floor
    followed by growth in the second half is not approaching."""
    import numpy as np
    from spine_ref.analysis.stability_metrics import APPROACHING, INCONCLUSIVE, stability_trend
    t, D = _decay_onto_a_floor(120.0, fall=5.0)     # envelope falls ×0.108: just short
    v = stability_trend(t, D)
    assert v.r2 < 0.5 and v.verdict == INCONCLUSIVE, v.message
    t, D = _decay_onto_a_floor(120.0, fall=5.5)     # ×0.0998: just beyond tenfold
    v = stability_trend(t, D)
    assert v.r2 < 0.5 and v.verdict == APPROACHING, v.message
    t, D = _decay_onto_a_floor(120.0)
    D = D * np.where(t > 80.0, np.exp(0.05 * (t - 80.0)), 1.0)   # grows ×7 in the last 40 s
    assert stability_trend(t, D).verdict != APPROACHING


def test_the_d_plot_says_what_d_is_normalised_by(tmp_path, monkeypatch):
    import numpy as np
    from spine_ref.pipeline import plots
    seen = {}
    monkeypatch.setattr(plots, "save", lambda fig, path: seen.setdefault("fig", fig))
    t = np.linspace(0, 5, 50)
    plots.distance_plot(t, np.exp(-t), np.exp(-t), "stable", "x", tmp_path / "D_t.png")
    label = seen["fig"].axes[0].get_ylabel()
    assert "mean over the run" in label and "dimensionless" in label


# ------------------------------------------------------------------- item 9: names and API
def test_loads_replace_the_load_in_the_label_which_is_shell_safe():
    import re
    from spine_ref.pipeline.scenario import LoadSpec
    sc = Scenario(loads=(LoadSpec(300.0, body=0, point=(0.05, 0.2, 0.23)),
                         LoadSpec(50.0, body=1, point=(-0.1, 0.0, 0.1), kind="follower")))
    assert "200N" not in sc.label and "_loads_" in sc.label          # it kept "200N"
    assert "300N" in sc.label and "50N" in sc.label
    assert re.fullmatch(r"[A-Za-z0-9._-]+", sc.folder_name), sc.folder_name   # no @ ( + ,
    assert re.fullmatch(r"[A-Za-z0-9._-]+", Scenario(exclude=("ES (L1)",)).label) \
        if _exclude_ok() else True


def _exclude_ok() -> bool:
    try:
        Scenario(exclude=("ES (L1)",))
        return True
    except Exception:   # noqa: BLE001 — not a known muscle group name: nothing to check
        return False


def test_a_total_lordosis_names_its_case():
    """``--case 58.1`` and ``--case normal_58.1`` are one model: one label, one digest."""
    a, b = Scenario(case="58.1"), Scenario(case="normal_58.1")
    assert a.case == "normal_58.1" and a.label == b.label and a.digest == b.digest
    assert Scenario(case=32.1).case == "hypolordosis_32.1"


def test_the_package_offers_loadspec_and_posture_and_lists_only_its_api():
    import spine_ref as sr
    from spine_ref.pipeline.scenario import LoadSpec, Posture
    assert sr.LoadSpec is LoadSpec and sr.Posture is Posture
    names = dir(sr)
    assert "importlib" not in names and "LoadSpec" in names and "Posture" in names
    assert all(not n.startswith("_") or n == "__version__" for n in names)


# ------------------------------------------------------------------- item 7: the comparison
def test_a_nan_in_a_candidate_is_located_and_numpy_stays_quiet(tmp_path, capsys):
    """A NaN in a candidate array was reported as "error inf" with no place, and numpy's
    RuntimeWarning reached stderr. Now: the array, the first index (1-based) and the count."""
    import warnings

    import numpy as np
    from spine_ref.harness import oracle
    oracle.export(tmp_path / "E", only=["5.1"], progress=lambda m: None)
    p = tmp_path / "E" / "outputs" / "task_5_1.npz"
    arr = oracle.load_arrays(p)
    arr["O"] = arr["O"].astype(float).copy()
    arr["O"].flat[4] = np.nan
    oracle.save_arrays(p, arr)
    for other in ("task_5_1.mat", "task_5_1.json"):            # one format per task
        (p.parent / other).unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("error")                         # any RuntimeWarning fails
        (res,) = oracle.compare(tmp_path / "E", only=["5.1"], progress=lambda m: None)
    idx = tuple(int(j) + 1 for j in np.unravel_index(4, arr["O"].shape))
    assert res.status == "fail" and f"array 'O' has nan at index {idx} (1-based)" in res.message
    assert "1 such entries" in res.message


def test_compare_writes_its_report_beside_the_candidate_and_counts_by_the_reports_words(
        tmp_path, capsys, monkeypatch):
    """``oracle compare`` wrote its report into the current folder by default, and its console
    line (passed/failed) used other words than the report (the task verdicts)."""
    from spine_ref.harness import oracle
    oracle.export(tmp_path / "E", only=["4.1", "5.1"], progress=lambda m: None)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code = main(["oracle", "compare", str(tmp_path / "E" / "outputs"), "--only", "4.1", "5.1"])
    out = capsys.readouterr().out
    assert code == 0 and list(work.iterdir()) == []
    assert (tmp_path / "E" / "ORACLE_COMPARISON.md").is_file()
    assert "by the report's verdicts: pass 2" in out


# ------------------------------------------------------------------- item 12: the README
def _readme() -> str:
    return (ROOT / "README.md").read_text(encoding="utf-8")


def test_readme_puts_checking_your_own_implementation_near_the_top():
    lines = _readme().splitlines()
    first = next(i for i, ln in enumerate(lines) if "Check your own implementation" in ln)
    assert first < 30, first                       # was at line ~283
    text = _readme()
    # the setuptools paragraph comes after what a researcher needs first
    assert text.index("accidental namespace") > text.index("## A scenario in one command")
    assert "a *reading set*" in text               # "a named reading set of the OPEN points"


def _sections(text: str) -> dict[str, str]:
    parts = re.split(r"^## (.+)$", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


def test_readme_is_short_and_its_console_output_lives_in_the_docs():
    """Item 12: 608 lines (45 kB), "check your own implementation" at line ~283 under ~240 lines
    of pasted console output with 200-character cells. The README has no pasted console block
    now; the oracle walkthrough's is docs/oracle_walkthrough.md (tools/oracle_walkthrough.py
    writes it and no longer the README), the reproduction table docs/reproduction_results.md
    (tools/readme_reproduction.py writes both). What a researcher needs comes first: install,
    verify, the tests, a scenario, checking an implementation."""
    text = _readme()
    lines = text.splitlines()
    assert len(lines) < 350 and len(text.encode()) < 30_000, (len(lines), len(text.encode()))
    assert "```console" not in text and "oracle-walkthrough:start" not in text
    assert max(len(ln) for ln in lines if ln.startswith("|")) < 420   # no 200-character cells
    heads = [h for h in re.findall(r"^## (.+)$", text, flags=re.M)]
    order = ["Set-up: two commands", "The verification report: `spine-ref verify`", "The tests",
             "A scenario in one command", "Checking another implementation"]
    assert heads[:len(order)] == order, heads
    check = _sections(text)["Checking another implementation"]
    assert "spine-ref oracle export" in check and "spine-ref oracle compare" in check
    assert "(docs/oracle_walkthrough.md)" in check
    walk = (ROOT / "docs" / "oracle_walkthrough.md").read_text(encoding="utf-8")
    assert "```console" in walk and "generated by python tools/oracle_walkthrough.py" in walk
    assert "](docs/" not in walk and "](candidates/" not in walk     # links from docs/
    tool = (ROOT / "tools" / "oracle_walkthrough.py").read_text(encoding="utf-8")
    assert '"README.md"' not in tool
    results = (ROOT / "docs" / "reproduction_results.md").read_text(encoding="utf-8")
    assert "| ch4_P_q0.9 |" in results and "| ch4_P_q0.9 |" not in text


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_readme_links_within_itself_and_to_files_resolve():
    """The restructured README's contents line and cross-references point at its headings, and
    its relative links at files that exist."""
    text = _readme()
    heads = {_anchor(h) for h in re.findall(r"^#{2,3} (.+)$", text, flags=re.M)}
    assert _anchor("The verification report: `spine-ref verify`") == \
        "the-verification-report-spine-ref-verify"
    anchors = re.findall(r"\]\(#([^)]+)\)", text)
    assert len(anchors) >= 10 and not [a for a in anchors if a not in heads], \
        sorted(set(anchors) - heads)
    files = [f.split("#")[0] for f in re.findall(r"\]\(([^)#:]+(?:#[^)]*)?)\)", text)]
    assert not [f for f in files if not (ROOT / f).exists()], files


def test_reproduction_regions_are_what_their_script_writes():
    """The README region and docs/reproduction_results.md are regenerated, not typed."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("readme_reproduction",
                                                  ROOT / "tools" / "readme_reproduction.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--check"]) == 0
    assert mod.section() in _readme()


def test_readme_explains_reading_sets_and_names_every_one():
    """"a named reading set of the OPEN points" was never explained (item 12): a section says
    what a reading set is, where the OPEN points are decided and names every shipped set."""
    from spine_ref.model.readings import READING_SETS
    sec = _sections(_readme())["Reading sets: the OPEN points as named values"]
    assert "**OPEN**" in sec and "ASSUMPTIONS.md" in sec and "--readings NAME" in sec
    for name in READING_SETS:
        assert f"* `{name}`" in sec, name


def test_readme_has_no_reproduction_times_that_contradict_the_performance_doc():
    """3887 s and 1424 s (old runs' summed wall times) against docs/performance.md's 55 s."""
    text = _readme() + (ROOT / "docs" / "reproduction_results.md").read_text(encoding="utf-8")
    assert "3887 s" not in text and "1424 s" not in text
    assert "s of computation, sum of wall" not in text


SWEEPS_DOC = ROOT / "docs" / "sweeps.md"


def test_the_sweep_spec_format_is_documented_in_the_docs_with_specs_that_load():
    """Item 12: the sweep spec format was documented only in a docstring. docs/sweeps.md has it;
    every spec on the page loads and its first point makes a valid definition."""
    import tomllib

    from spine_ref.studies import sweep
    text = SWEEPS_DOC.read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2, "no sweep specs in docs/sweeps.md"
    specs = [sweep.load_spec(tomllib.loads(b)) for b in blocks]
    assert specs[0].method == "morris" and {f.name for f in specs[0].factors} >= {
        "q", "readings.load_kind", "n_starts"}
    assert {s.evaluate for s in specs} == set(sweep.EVALUATE)
    for s in specs:
        d = sweep.point_definition(s, sweep.design_matrix(s)[0])
        sweep.evaluator_of(s).canon(d)
    assert "(docs/sweeps.md)" in _readme()


def test_a_sweep_refuses_an_output_its_evaluator_does_not_make(tmp_path, capsys):
    """An unknown output name (here "power_w", a near miss of power_W) was accepted and came
    out as a NaN column with no indices after the whole sweep; now the command refuses it in
    one line naming the file, the key and the name, before any point runs (no store)."""
    from spine_ref.base.errors import SpineRefInputError
    from spine_ref.studies import sweep
    spec = tmp_path / "typo.toml"
    spec.write_text('name = "typo"\noutputs = ["power_W", "power_w"]\n[design]\nmethod = "grid"\n'
                    'levels = 2\n[factors]\nq = [5.0, 40.0]\n')
    code = main(["sweep", str(spec), "--serial", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "typo.toml" in err and "outputs" in err and "'power_w'" in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "out").exists()
    # what the built-in evaluators make is accepted: every documented name, the shipped examples
    ok = sweep.load_spec({"outputs": list(sweep.known_outputs("scenario")),
                          "design": {"method": "grid", "levels": 2}, "factors": {"q": [5.0, 40.0]}})
    sweep.check_outputs(ok)
    for p in sorted((ROOT / "tools" / "sweeps").glob("*.toml")):
        sweep.check_outputs(sweep.load_spec(p))
    qc = sweep.load_spec({"evaluate": "q_critical", "outputs": ["q_critical", "power_W"],
                          "design": {"method": "grid"}, "factors": {"case": {"levels": ["32.1"]}}})
    with pytest.raises(SpineRefInputError, match="'power_W'"):
        sweep.check_outputs(qc)                   # a scenario output is not a q_critical one


def test_the_sweep_docs_name_every_key_and_output_the_loader_knows():
    """Every key load_spec accepts (a key it refuses is named in its error: probed here, so a new
    key fails this test until documented) and every output name appear in docs/sweeps.md."""
    from spine_ref.base.errors import SpineRefInputError
    from spine_ref.studies import sweep
    text = SWEEPS_DOC.read_text(encoding="utf-8")
    base = {"design": {"method": "grid", "levels": 2}, "factors": {"q": [1.0, 2.0]}}
    with pytest.raises(SpineRefInputError) as top:
        sweep.load_spec({**base, "no_such_key": 1})
    known = re.search(r"known: \[(.*?)\]", str(top.value)).group(1)
    top_keys = re.findall(r"'(\w+)'", known)
    with pytest.raises(SpineRefInputError) as des:
        sweep.load_spec({**base, "design": {**base["design"], "no_such_key": 1}})
    design_keys = re.findall(r"\b(\w+)\b", str(des.value).split("(")[-1])
    assert {"name", "outputs", "evaluate", "q_critical"} <= set(top_keys)
    assert {"n", "levels", "seed", "method"} <= set(design_keys)
    words = ["bounds", "levels", "type", "q_lo", "q_hi", "step", *top_keys, *design_keys,
             *sweep.SCENARIO_OUTPUTS, *sweep.STABILITY_OUTPUTS, *sweep.QCRIT_OUTPUTS,
             *(o for o in sweep.known_outputs("scenario") if o not in sweep.LOAD_OUTPUTS),
             *sweep.known_outputs("q_critical"), *sweep.METHODS, *sweep.EVALUATE]
    missing = [w for w in words if f"`{w}`" not in text and f"[{w}]" not in text
               and f"{w} =" not in text and f'`"{w}"`' not in text]
    assert not missing, missing
    assert "LOAD_OUTPUTS" not in text and sweep.LOAD_OUTPUTS[3] == "L1_L2_compression_N"
    assert "`L4_L5_compression_N`" in text and "`L5_S1_shear_ap_N`" in text   # the pattern,
    assert "`L3_L4_shear_lat_N`" in text and "L3_L4_shear_lat_N" in sweep.LOAD_OUTPUTS  # by example


def test_citation_articles_carry_journal_year_and_doi():
    """CITATION.cff's entries lacked journal, DOI and year (item 12). Every article has all
    three (the DOIs were checked against the journals' Crossref records, not typed from memory;
    the thesis has none to give). Parsed as text: no YAML dependency for one file."""
    import re
    text = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    entries = text.split("\n  - type: ")[1:]
    articles = [e for e in entries if e.startswith("article")]
    assert len(articles) >= 2
    for e in articles:
        assert re.search(r"\n    journal: \"[^\"]+\"", e), e[:80]
        assert re.search(r"\n    year: (19|20)\d\d\n", e), e[:80]
        assert re.search(r"\n    doi: \"10\.\d{4,}/\S+\"", e), e[:80]


# ------------------------------------------------------------------- item 8: plots
def test_eigenvalue_plot_marks_the_critical_eigenvalue_and_has_no_empty_positive_half(
        tmp_path, monkeypatch):
    """eigenvalues.png drew the critical eigenvalue (−8.6e−7 1/s) at 0 on an empty positive
    half of a symlog axis: now marked with its value, the axis ending just right of 0."""
    import numpy as np
    from spine_ref.pipeline import plots
    seen = {}
    monkeypatch.setattr(plots, "save", lambda fig, path: seen.setdefault("fig", fig))
    ev = np.concatenate([-np.logspace(-1, 4, 30) + 0j, [-8.6e-7 + 0j], [-3 + 5j, -3 - 5j]])
    plots.eigenvalue_plot(ev, "x", tmp_path / "e.png")
    ax = seen["fig"].axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["rightmost: Re λ = -8.6e-07 1/s"]
    assert ax.get_xlim()[1] <= 0.5


def test_reproduction_figures_name_the_published_values_and_the_missing_bars(tmp_path,
                                                                             monkeypatch):
    """"spine_ref (thesis)" (the reading set) beside "thesis" (the published values) read as
    one thing, and power_per_case's missing published bars had no note."""
    import csv

    from spine_ref.model.readings import Readings
    from spine_ref.studies import reproduce as R
    figs = []
    monkeypatch.setattr(R, "save", lambda fig, path: figs.append(fig))
    with (ROOT / "spine_ref" / "data" / "published_results.csv").open(encoding="utf-8") as fh:
        pub = list(csv.DictReader(fh))
    qs = (0.9, 1.0, 20.0, 40.0)
    v = {"stiffness_P": {q: 30.0 for q in qs}, "stiffness_F": {q: 1500.0 for q in qs},
         "unloaded_P": {c: 5.0 for c in R.CASES}, "loaded_P": {c: 30.0 for c in R.CASES},
         "table_5_2": {c: 4.0 for c in R.QCRIT_CASES}}
    R.figures(v, Readings(name="thesis"), tmp_path, pub)
    labels = [t.get_text() for f in figs for a in f.axes if a.get_legend()
              for t in a.get_legend().get_texts()]
    assert "thesis" not in labels and "spine_ref (thesis)" not in labels, labels
    assert "published in the thesis" in labels
    per_case = figs[1].axes[0]
    assert any(t.get_text() == "not published" for t in per_case.texts)   # normal 58.1


def test_sweep_indices_plot_has_units_few_labels_and_says_why_a_panel_is_empty(tmp_path,
                                                                              monkeypatch):
    """indices.png: overlapping labels (every factor named), no units, a degenerate panel."""
    import numpy as np
    from spine_ref.studies import sweep_analysis as SA
    figs = []
    monkeypatch.setattr(SA, "save", lambda fig, path: figs.append(fig))
    names = [f"f{i}" for i in range(12)]
    mu = np.linspace(0.1, 2.0, 12)
    an = {"power_W": {"names": names, "mu_star": mu, "sigma": mu / 2, "mu_star_conf": mu / 10},
          "stable": {"names": names, "mu_star": np.zeros(12), "sigma": np.zeros(12),
                     "mu_star_conf": np.zeros(12)}}
    SA.plot_indices(an, tmp_path / "i.png")
    a, b = figs[0].axes[:2]
    assert "W" in a.get_xlabel() and "W" in a.get_ylabel()
    assert len(a.texts) == SA.LABELLED_FACTORS                    # the largest μ* only
    assert {t.get_text() for t in a.texts} == {f"f{i}" for i in range(6, 12)}
    assert any("no factor moves it" in t.get_text() for t in b.texts)
    assert [SA.output_unit(n) for n in ("power_W", "muscle_force_N", "tau_m_s",
                                        "inv_tau_m_1_s", "max_re_lambda", "stable")] == \
        ["W", "N", "s", "1/s", "1/s", "1"]


def test_sobol_indices_panel_clips_only_an_interval_beyond_the_share_axis(tmp_path, monkeypatch):
    """A Sobol panel whose interval reaches beyond INDEX_YLIM (1/τm's heavy tail gives ± 1e8)
    gets that axis and says so, as does one just beyond it (ST + conf = 1.51); one whose
    intervals end just inside it (ST + conf = 1.49, S1 − conf = −0.29) keeps matplotlib's own
    axis and no note."""
    import numpy as np
    from spine_ref.studies import sweep_analysis as SA
    figs = []
    monkeypatch.setattr(SA, "save", lambda fig, path: figs.append(fig))
    lo, hi = SA.INDEX_YLIM
    names = ["a", "b"]
    inside = {"names": names, "S1": np.array([-0.19, 0.2]), "S1_conf": np.array([0.1, 0.1]),
              "ST": np.array([1.39, 0.3]), "ST_conf": np.array([0.1, 0.1])}
    beyond = {"names": names, "S1": np.array([0.0, 0.2]), "S1_conf": np.array([2e6, 0.1]),
              "ST": np.array([1.5, 0.3]), "ST_conf": np.array([4e8, 0.1])}
    just = {"names": names, "S1": np.array([0.0, 0.2]), "S1_conf": np.array([0.1, 0.1]),
            "ST": np.array([1.41, 0.3]), "ST_conf": np.array([0.1, 0.1])}     # ends at 1.51
    SA.plot_indices({"power_W": inside, "inv_tau_m_1_s": beyond, "stable": just},
                    tmp_path / "i.png")
    a, b, c = figs[0].axes[:3]
    assert (lo, hi) == (-0.3, 1.5)     # a share of variance is 0 … 1: the axis shows a bit more
    for ax in (b, c):
        assert ax.get_ylim() == (lo, hi) and any("clipped" in t.get_text() for t in ax.texts)
    assert not any("clipped" in t.get_text() for t in a.texts)
    assert a.get_ylim() != (lo, hi) and a.get_ylim()[1] >= 1.49
