"""Issue 19 — the rough edges a new user hit (items 1, 6–11 of the issue; spine_ref's face).

Each test reproduces what the issue saw and asserts the fixed behaviour, so on the code before
the fix it fails (the failure it would show is noted in the docstring).
"""
import json
from pathlib import Path

import numpy as np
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
    from spine_ref.studies import reproduce as R
    from spine_ref.model.readings import get_readings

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
    from spine_ref.studies.sweep import design_matrix, load_spec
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

    from spine_ref.harness import oracle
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

    from spine_ref.pipeline.spine_main import Scenario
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


# ------------------------------------------------------------------- 7. help and messages
def _all_parsers(parser, path=("spine-ref",)):
    """(command path, parser) of the parser and every subparser below it."""
    import argparse
    yield path, parser
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                yield from _all_parsers(sp, path + (name,))


def test_every_option_has_help_and_states_its_default():
    """Item 7: `run`'s --seed, --no-simulation, --no-plots had no help, --case no stated default,
    export-osim's gains no defaults. Every action of every (sub)command now has a help text, and
    every option taking a value says what it is when not given ("default …", or required)."""
    import argparse

    from spine_ref.cli import build_parser
    missing, no_default, seen = [], [], 0
    for path, parser in _all_parsers(build_parser()):
        for a in parser._actions:
            if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            seen += 1
            name = " ".join(path) + " " + (a.option_strings[0] if a.option_strings else a.dest)
            if not (a.help or "").strip():
                missing.append(name)
            elif a.option_strings and a.nargs != 0 and not a.required \
                    and "default" not in a.help.lower():
                no_default.append(name)
    assert seen > 60                         # the walk reached every subcommand's options
    assert not missing, f"options without help: {missing}"
    assert not no_default, f"options whose help does not state the default: {no_default}"


def test_version_names_the_commit(capsys):
    """Item 7: there was no ``spine-ref --version``."""
    import re
    import subprocess

    import spine_ref
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith(f"spine-ref {spine_ref.__version__} (")
    if (ROOT / ".git").exists():
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
        m = re.search(r"commit ([0-9a-f]{12})", out)
        assert m and head.startswith(m.group(1)), out


def test_oracle_export_and_compare_have_their_own_help():
    """Item 7: `oracle export --help` and `oracle compare --help` printed the same text, with
    DIR, --only and compare's default --out (the current folder) unexplained."""
    from spine_ref.cli import build_parser
    parsers = dict(_all_parsers(build_parser()))
    ex = parsers[("spine-ref", "oracle", "export")].format_help()
    co = parsers[("spine-ref", "oracle", "compare")].format_help()
    assert ex != co
    assert "--out" not in ex and "--allow-missing" not in ex      # compare's options only there
    assert "the current folder" in co and "ORACLE_COMPARISON.md" in co
    assert "default: all 33" in ex and "default: all 33" in co
    assert "candidate's folder" in co and "folder to write" in ex


def test_usage_error_is_one_line_with_a_hint(capsys):
    """Item 7: argparse usage errors were six lines (the usage block) where the README promises
    one line."""
    with pytest.raises(SystemExit) as e:
        main(["run", "--starts", "0"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("spine-ref run: error: argument --starts: must be between 1 and")
    assert "see 'spine-ref run --help'" in err
    with pytest.raises(SystemExit):
        main(["nonsense"])
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("argv, flag, field", [
    (["run", "--load", "-5"], "option --load", "load_N"),
    (["run", "--time", "1e9"], "option --time", "t_end"),
    (["run", "--seed", "-1"], "option --seed", "'seed'"),
    (["export-osim", "x.txt", "--no-activations"], "argument PATH", "'PATH'"),
])
def test_errors_name_the_option_the_user_typed(tmp_path, capsys, argv, flag, field):
    """Item 7: errors named internal fields ('load_N', 't_end') instead of the flags."""
    assert main([*argv] + (["--out", str(tmp_path)] if argv[0] == "run" else [])) == 2
    err = capsys.readouterr().err
    assert flag in err and field not in err, err


def test_scenario_file_errors_name_the_file_and_its_field(tmp_path, capsys):
    """With --scenario FILE the user typed field names, so the error names the file and field."""
    sc = tmp_path / "sc.json"
    sc.write_text('{"load_N": -3}', encoding="utf-8")
    assert main(["run", "--scenario", str(sc), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"file '{sc}', field 'load_N'" in err


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs a /proc file system")
def test_out_in_proc_says_what_is_wrong(capsys):
    """Item 7: ``--out /proc/foo`` said "not writable (No such file or directory)" — /proc
    exists, and it is not missing: it does not accept new files."""
    assert main(["run", "--out", "/proc/foo"]) == 2
    err = capsys.readouterr().err
    assert "'/proc/foo' cannot be created" in err and "does not accept new files" in err
    assert "not writable (No such file" not in err


def test_load_sheet_in_cm_names_its_column(tmp_path):
    """Item 7: a load sheet typed in cm was refused "(column 'z_m')" — its column is
    ``origin_z_m`` (the shipped load's origin is at z = 0.2302 m, so 23.02 in cm)."""
    import openpyxl

    from spine_ref.base.errors import SpineRefInputError
    from spine_ref.model.load_forcefile import default_forcefile_path
    from spine_ref.pipeline.spine_main import Scenario, scenario_model
    wb = openpyxl.load_workbook(default_forcefile_path())
    for ws in wb:
        for row in ws.iter_rows(min_row=2):
            for c in row[3:6] + row[7:10]:
                c.value = 100 * c.value
    p = tmp_path / "load_cm.xlsx"
    wb.save(p)
    with pytest.raises(SpineRefInputError) as e:
        scenario_model(Scenario(forcefile=str(p)))
    assert "column 'origin_z_m'" in str(e.value) and "23.02 m" in str(e.value)


def test_study_help_times_are_the_measured_ones():
    """Item 7: `study --help` stated times 6–15× too high ("about 4 minutes" for a study measured
    at 30 s). The times now come from spine_ref/data/study_times.json (tools/study_times.py),
    with its date and machine."""
    from spine_ref.cli import STUDY_TIMES, _duration, build_parser
    times = json.loads(STUDY_TIMES.read_text(encoding="utf-8"))
    parsers = dict(_all_parsers(build_parser()))
    text = " ".join(parsers[("spine-ref", "study")].description.split())
    for name in ("stiffness", "lordosis", "qcritical"):
        m = times[name]
        assert {"cpu_s", "wall_s", "date", "machine", "load_average"} <= set(m)
        assert f"≈ {_duration(m['cpu_s'])} of computing" in text
    assert "about 4 minutes" not in text and "about 5 minutes" not in text
    assert times["qcritical"]["date"] in text and times["qcritical"]["machine"] in text
    assert _duration(4.2) == "4 s" and _duration(150) == "2 min" and _duration(30) == "30 s"


def test_qcritical_study_writes_the_promised_csv(tmp_path):
    """Item 7: the qcritical study promised a CSV and wrote only summary.json. qcritical.csv has
    one row per q the search tried; q_critical is the smallest stable q tried."""
    import csv

    from spine_ref.studies.study_runner import run_study
    folder = run_study("qcritical", tmp_path, n_starts=1, progress=lambda m: None)
    with (folder / "qcritical.csv").open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    qc = summary["q_critical"]["q_critical"]
    assert len(rows) == len(summary["q_critical"]["runs"]) >= 2
    qs = [float(r["q"]) for r in rows]
    assert qs == sorted(qs)
    stable = [float(r["q"]) for r in rows if r["stable_optimum"] == "True"]
    assert stable and min(stable) == qc == float(rows[0]["q_critical"])


def test_opensim_logs_stay_off_stdout(tmp_path):
    """Item 7: OpenSim printed "[info] Loaded model …" on stdout (and wrote opensim.log into the
    working folder) when an exported model was loaded back (verify's OpenSim checks)."""
    import os
    import subprocess
    import sys

    pytest.importorskip("opensim")
    osim_path = tmp_path / "m.osim"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "spine_ref.cli", "export-osim", str(osim_path),
                        "--no-activations"], capture_output=True, text=True, cwd=tmp_path,
                       env=env, timeout=300)
    assert p.returncode == 0 and p.stdout == f"wrote {osim_path}\n", p.stdout
    code = ("from verification_tasks.references.opensim_runner import ExportedOsim; "
            "from spine_ref.model.model_parameters import lordosis_case; "
            f"ExportedOsim({str(osim_path)!r}, lordosis_case('normal_58.1'))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=tmp_path, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout == "" and "[info]" not in p.stderr
    assert not (tmp_path / "opensim.log").exists()


# ------------------------------------------------------------------- 11. a picture of the trunk
@pytest.fixture(scope="module")
def thesis_optimum():
    """The thesis scenario's optimum (one start: the figure's properties do not depend on which
    optimum; no simulation)."""
    from spine_ref.pipeline.spine_main import Scenario, run_scenario
    return run_scenario(Scenario(simulate=False, spread=False, n_starts=1))


def _by_gid(fig, gid):
    hits = [a for ax in fig.axes for a in ax.get_children() if a.get_gid() == gid]
    assert len(hits) == 1, (gid, len(hits))
    return hits[0]


def test_trunk_figure_draws_the_kinematics(thesis_optimum):
    """Item 11: nothing drew the model. plot_trunk's muscle lines run through the path points
    of the posture — each muscle's origin (slot 0 of its M row), nodes (slots 2…) and terminal
    (slot 1), placed here by R_b·p + O_b from the kinematics (docs/model.md §3), not by the
    plotting code's path arrays — and their colours are ordered by activation; the bodies run
    from origin to origin; the load arrow starts at its point and points along the force."""
    import matplotlib.pyplot as plt

    import spine_ref
    from spine_ref.frames.kinematics import kinematics
    from spine_ref.pipeline.plots import LOAD_ARROW_M_PER_N, plot_trunk
    from spine_ref.pipeline.spine_main import scenario_model
    res = thesis_optimum
    model = scenario_model(res.scenario)
    alpha = np.asarray(res.optimization.alpha)
    fig = spine_ref.plot_trunk(res)            # the API: exported from spine_ref
    assert spine_ref.plot_trunk is plot_trunk
    kin = kinematics(model.params, np.zeros(36))
    R, O = kin.R, kin.O

    def placed(m):                              # the muscle's points in geometric order
        k = int(round(model.M[m, 0]))
        slots = [0, *range(2, k), 1]
        return np.array([R[int(model.M[m, 4 + 4 * s])] @ model.M[m, 1 + 4 * s:4 + 4 * s]
                         + O[int(model.M[m, 4 + 4 * s])] for s in slots])

    order = np.argsort(alpha, kind="stable")
    for view, h in (("sagittal", 1), ("frontal", 0)):
        lc = _by_gid(fig, f"muscles_{view}")
        segs, drawn_alpha = lc.get_segments(), np.asarray(lc.get_array())
        assert len(segs) == model.n_muscles == 90
        assert np.all(np.diff(drawn_alpha) >= 0)              # most active drawn last (on top)
        np.testing.assert_array_equal(drawn_alpha, alpha[order])
        for i, m in enumerate(order):
            np.testing.assert_allclose(segs[i], placed(m)[:, [h, 2]], atol=1e-12)
        # colours: the colour map at α/max α, so the most active is the map's top colour
        assert lc.norm.vmin == 0 and lc.norm.vmax == pytest.approx(alpha.max())
        rgba = lc.to_rgba(drawn_alpha)
        np.testing.assert_allclose(rgba[-1], lc.cmap(1.0))
        np.testing.assert_allclose(rgba[0], lc.cmap(lc.norm(alpha.min())))
        # bodies 1…6 span from their origin to the origin of the body above
        for b in range(1, 7):
            xy = _by_gid(fig, f"body{b}_{view}").get_xy()[:4]
            axis_mid = (xy[0] + xy[1]) / 2, (xy[2] + xy[3]) / 2
            np.testing.assert_allclose(axis_mid[0], O[b][[h, 2]], atol=1e-12)
            np.testing.assert_allclose(axis_mid[1], O[b - 1][[h, 2]], atol=1e-12)
        np.testing.assert_allclose(_by_gid(fig, f"discs_{view}").get_xydata(),
                                   O[:6][:, [h, 2]], atol=1e-12)
        # the thesis load: 200 N straight down at its point on body 0 (docs/model.md §4)
        arrow = _by_gid(fig, f"load0_{view}")
        p = R[0] @ model.E[0, 1:4] + O[0]
        np.testing.assert_allclose(arrow.xyann, p[[h, 2]], atol=1e-12)
        tip = p + np.array([0.0, 0.0, -200.0]) * LOAD_ARROW_M_PER_N
        np.testing.assert_allclose(arrow.xy, tip[[h, 2]], atol=1e-12)
    plt.close(fig)


def test_run_writes_the_trunk_figure(tmp_path, capsys):
    """Item 11: `spine-ref run` writes trunk.png into the results folder."""
    assert main(["run", "--no-simulation", "--no-spread", "--starts", "1",
                 "--out", str(tmp_path)]) == 0
    (folder,) = tmp_path.iterdir()
    png = folder / "trunk.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from matplotlib.image import imread
    img = imread(png)
    assert img.shape[0] > 600 and img.shape[1] > 900     # two views side by side


# ------------------------------------------------------------------- 10. README
def _readme_numbers():
    import importlib.util
    spec = importlib.util.spec_from_file_location("readme_numbers_t19",
                                                  ROOT / "tools" / "readme_numbers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_scenario_block_keeps_the_printed_timings_and_results_lines(monkeypatch, tmp_path):
    """Item 10: the README's scenario block left out the ``timings:`` and ``results in …``
    lines the command prints. The generator keeps every printed line (the results folder as the
    README's command, with the default --out, names it), and --check masks only the seconds."""
    import spine_ref.cli
    rn = _readme_numbers()
    printed = ["scenario X: stable — fake", "  timings: optimisation 0.56 s, total 3.95 s"]

    def fake_main(argv):
        out = Path(argv[argv.index("--out") + 1])
        (out / "X_0123456789ab").mkdir(parents=True)
        print("\n".join(printed))
        print(f"results in {out / 'X_0123456789ab'}")
        return 0
    monkeypatch.setattr(spine_ref.cli, "main", fake_main)
    block, _, folder = rn.run_scenario_cli()
    assert block.splitlines() == printed + ["results in results/X_0123456789ab"]
    assert folder.name == "X_0123456789ab"
    other = block.replace("0.56 s", "0.71 s").replace("3.95 s", "12.10 s")
    assert rn.without_seconds(other) == rn.without_seconds(block) != block
    assert rn.without_seconds(block.replace("stable", "unstable")) != rn.without_seconds(block)


def test_readme_install_size_and_venv(tmp_path):
    """Item 10: no word on a virtual environment or the install's size. The size is measured
    (readme_numbers.install_size: the installed files of spine_ref's dependency closure) and is at
    least numpy's and scipy's installed files, counted here directly."""
    from importlib import metadata
    rn = _readme_numbers()
    gb, n = rn.install_size()

    def size(name):
        d = metadata.distribution(name)
        return sum(Path(d.locate_file(f)).stat().st_size for f in d.files
                   if Path(d.locate_file(f)).is_file())
    assert gb * 1e9 >= size("numpy") + size("scipy") and n >= 12
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "python -m venv" in readme and "<!-- readme_numbers:install_size -->" in readme
    assert "docs/figures/thesis_scenario_trunk.png" in readme
    assert (ROOT / "docs" / "figures" / "thesis_scenario_trunk.png").is_file()
    walk = (ROOT / "tools" / "oracle_walkthrough.py").read_text(encoding="utf-8")
    assert "take minutes" not in walk and "timed_full_export" in walk


def test_only_the_commands_own_options_are_named():
    """An error on a field the command does not take from an option (a case name in the
    published table `reproduce` reads) is not attributed to an option the command lacks."""
    from types import SimpleNamespace

    from spine_ref.cli import in_users_words
    from spine_ref.base.errors import SpineRefInputError
    exc = SpineRefInputError("unknown case 'x' in the published table", parameter="case")
    assert in_users_words(exc, SimpleNamespace(command="reproduce")) == str(exc)
    assert in_users_words(exc, SimpleNamespace(command="run")).startswith("option --case:")
    exc = SpineRefInputError("must be >= 0", parameter="n_starts")
    assert in_users_words(exc, SimpleNamespace(command="study")) == "option --starts: must be >= 0"
