"""The repository stands on its own (issue 17, deliverable 2).

* nothing reads a path outside the repository: an audit hook records every file a representative
  run opens (tests/standalone_probe.py), and a static scan of every tracked file for paths to the
  old data folder beside the repository;
* the published tables live with the harness (verification_tasks/references/published/, SHA-256 in
  its README) and the checks take their reference from there, never from the port's inputs;
* a fresh clone with nothing beside it gives the same report as this checkout;
* the built wheel carries every file the harness reads, and an installed wheel verifies from any
  folder with the same report.
"""
from __future__ import annotations

import csv
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

from spine_ref.model import model_parameters as mp
from verification_tasks import group02, inputs
from verification_tasks import references as refs
from verification_tasks.registry import ERROR, FAIL, Context, evaluate, get_task

ROOT = Path(__file__).resolve().parent.parent
PROBE = Path(__file__).resolve().parent / "standalone_probe.py"
sys.path.insert(0, str(PROBE.parent))
import standalone_probe  # noqa: E402  (the probe's task lists: one home)

VERIFY_TASKS = standalone_probe.VERIFY_TASKS


def _git(*args, cwd=ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                          text=True).stdout


needs_git = pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                               reason="not a git checkout (or git missing)")


def _env(pythonpath: Path) -> dict:
    """Environment of a child run importing spine_ref from ``pythonpath`` only (the editable
    install's path comes after PYTHONPATH on sys.path)."""
    env = dict(os.environ, PYTHONPATH=str(pythonpath), OPENBLAS_NUM_THREADS="1")
    env.pop("PYTEST_CURRENT_TEST", None)
    return env


def _verify(pythonpath: Path, cwd: Path, out: Path, only=VERIFY_TASKS) -> str:
    """``spine-ref verify --only …`` in a child interpreter; the markdown report's text."""
    args = [sys.executable, "-c", "import sys, spine_ref; print(spine_ref.__file__, "
            "file=sys.stderr); from spine_ref.cli import main; sys.exit(main(sys.argv[1:]))",
            "verify", "--out", str(out)] + (["--only", *only] if only else [])
    pr = subprocess.run(args, cwd=cwd, env=_env(pythonpath), capture_output=True, text=True)
    assert pr.returncode in (0, 1), pr.stderr[-3000:]
    first = pr.stderr.splitlines()[0]
    assert Path(first).resolve().is_relative_to(pythonpath.resolve()), \
        f"child imported spine_ref from {first}, not from {pythonpath}"
    return (out / "VERIFICATION.md").read_text(encoding="utf-8")




# ---------------------------------------------------------------------------------------------
# nothing outside the repository
@pytest.fixture(scope="module")
def probe(tmp_path_factory) -> dict:
    """The representative run (import, verify of a few tasks with the report, oracle export and
    compare) in a fresh interpreter with an audit hook on "open"."""
    d = tmp_path_factory.mktemp("probe")
    work = d / "work"
    work.mkdir()
    pr = subprocess.run([sys.executable, str(PROBE), str(d / "opened.json"), str(work)],
                        cwd=work, env=_env(ROOT), capture_output=True, text=True)
    assert pr.returncode == 0, pr.stderr[-3000:]
    info = json.loads((d / "opened.json").read_text(encoding="utf-8"))
    assert info["status"] == [0, 0, 0], info["status"]    # the run itself passed
    info["work"] = str(work)
    return info


@pytest.fixture(scope="module")
def checkout_report(probe) -> str:
    """The markdown report of this checkout for the probe's tasks: the one the representative run
    (``probe``, spine_ref imported from this checkout) wrote with ``verify --only VERIFY_TASKS``,
    rather than a second run of the same command."""
    assert probe["spine_ref"].startswith(str(ROOT))
    return (Path(probe["work"]) / "report" / "VERIFICATION.md").read_text(encoding="utf-8")


#: what a run may open besides the repository: the Python installation and its site-packages
#: (sys.prefix & co., sysconfig's paths), the temporary folder (openpyxl's and our own atomic
#: writes), the kernel's pseudo-files (/proc, /sys, /dev: CPU and memory probes of numpy/numba)
#: and /etc/mime.types (read by the standard library's mimetypes at its first use).
def _allowed_roots(info) -> list[Path]:
    roots = [ROOT, Path(tempfile.gettempdir()), Path(info["work"]), Path("/proc"), Path("/sys"),
             Path("/dev"), Path("/etc/mime.types")]
    roots += [Path(p) for p in info["prefixes"] + info["paths"]]
    roots += [Path(p) for p in sys.path if p and "site-packages" in p]
    return [r.resolve() for r in roots]


def _outside(info) -> list[str]:
    roots = _allowed_roots(info)
    # the data folder beside the repository is outside even when the repository itself sits in
    # the temporary folder (a CI clone in /tmp with shared/ beside it would otherwise pass as tmp)
    beside = [(ROOT.parent / "shared").resolve()]
    return [p for p in info["opened"]
            if any(Path(p).resolve().is_relative_to(b) for b in beside)
            or not any(Path(p).resolve().is_relative_to(r) for r in roots)]


def test_representative_run_opens_nothing_outside_the_repository(probe):
    """Fails on the tree before issue 17: tasks 2.1–2.4 opened ../shared/data/*.csv."""
    assert probe["spine_ref"].startswith(str(ROOT)), probe["spine_ref"]
    outside = _outside(probe)
    assert not outside, f"files opened outside the repository: {outside}"
    # the hook did see the run: the published tables and the port's inputs were opened
    opened = set(probe["opened"])
    assert str(refs.PUBLISHED_DIR / "skeletal_coordinates.csv") in opened
    assert str(group02.REPO_DATA / "skeletal_coordinates.csv") in opened


def test_representative_run_writes_only_what_was_asked_into_the_current_folder(probe):
    """The report, the export and the comparison report, each where its flag said; nothing else
    (before issue 17 OpenSim's opensim.log appeared here from task 7.1)."""
    assert sorted(p.name for p in Path(probe["work"]).iterdir()) == ["compare", "export", "report"]


def test_the_outside_rule_flags_a_path_beside_the_repository(probe):
    """The judge itself can fail: a read of the old data folder beside the repository is caught."""
    fake = dict(probe, opened=probe["opened"] + [str(ROOT.parent / "shared" / "data" / "x.csv")])
    assert _outside(fake) == [str(ROOT.parent / "shared" / "data" / "x.csv")]


#: paths to the data folder that used to sit beside the repository (or to anything beside it)
_BESIDE = re.compile(r"\.\./shared|/work/shared|shared/data|parent\s*/\s*[\"']shared[\"']"
                     r"|parents\[\d\]\s*/\s*[\"']shared[\"']")


_SCAN_EXEMPT = ("tests/test_standalone.py", "tests/test_no_spec_refs.py", "VERIFICATION.md")


def test_no_tracked_file_names_a_path_beside_the_repository():
    """Code, tools, docs, reports, ASSUMPTIONS.md, README: no path to ../shared (fails before
    issue 17: group02.py, reproduce.py, tools/build_spreadsheets.py, tests, docs)."""
    hits = []
    for rel in _git("ls-files").splitlines() if (ROOT / ".git").exists() else []:
        p = ROOT / rel
        # the two guard tests name the old forms on purpose; VERIFICATION.md is generated from
        # the code (scanned here) and checked word for word by the fresh-clone test below
        if rel in _SCAN_EXEMPT or not p.is_file():
            continue
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue                    # binary (xlsx, npz, mat)
        hits += [f"{rel}:{i}: {line.strip()[:100]}" for i, line in enumerate(text.splitlines(), 1)
                 if _BESIDE.search(line)]
    assert not hits, "\n".join(hits)


def test_the_static_scan_sees_the_old_forms():
    for line in ('SHARED = ROOT.parent / "shared" / "data"', "reference ../shared/data/x.csv",
                 'Path("/work/shared/data/published_results.csv")', "copy of `shared/data/x`"):
        assert _BESIDE.search(line), line


# ---------------------------------------------------------------------------------------------
# the published tables live with the harness
def test_published_tables_have_the_hashes_their_readme_states():
    """Every published table is listed in README.md with its SHA-256 and matches it: an edit of
    a reference table is deliberate (README updated) or this fails."""
    text = (refs.PUBLISHED_DIR / "README.md").read_text(encoding="utf-8")
    stated = dict(re.findall(r"^\| `([^`]+\.csv)` \| `([0-9a-f]{64})` \|$", text, re.M))
    files = sorted(p.name for p in refs.PUBLISHED_DIR.glob("*.csv"))
    assert sorted(stated) == files
    for name, h in stated.items():
        assert hashlib.sha256((refs.PUBLISHED_DIR / name).read_bytes()).hexdigest() == h, name


def test_port_lordosis_cases_equal_the_published_tables():
    """The port's lordosis presets (spine_ref/data/lordosis_cases.csv as model_parameters loads
    it) against the published Tables A-1/A-2 parsed here: same cases, same angles (deg)."""
    with refs.published_table("lordosis_cases.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    cols = ["L0_deg", "L1_deg", "L2_deg", "L3_deg", "L4_deg", "L5_deg", "pelvis_deg"]
    assert sorted(mp.lordosis_cases()) == sorted(r["case"] for r in rows if r["case"]
                                                 in mp.lordosis_cases())
    for r in rows:
        if r["case"] not in mp.lordosis_cases():
            continue
        np.testing.assert_array_equal(np.asarray(mp.lordosis_case(r["case"]).Lord_Angs, float),
                                      [float(r[c]) for c in cols], err_msg=r["case"])
    assert len([r for r in rows if r["case"] in mp.lordosis_cases()]) >= 5


def _fresh(task_id):
    return evaluate(get_task(task_id), Context())


@pytest.mark.parametrize("task_id, name", [("2.1", "skeletal_coordinates.csv"),
                                           ("2.3", "muscle_paths.csv")])
def test_tasks_2_1_2_3_fail_when_the_port_input_differs_from_the_published_table(
        monkeypatch, tmp_path, task_id, name):
    """The check compares the port's input with the harness's copy — not with itself: one digit
    changed in the port's copy fails the task (both sides read the same file before issue 17 in
    a clone without ../shared)."""
    for f in group02.REPO_DATA.iterdir():
        if f.is_file():
            shutil.copy(f, tmp_path / f.name)
    text = (tmp_path / name).read_text(encoding="utf-8")
    i = text.index("\n") + 1 + text[text.index("\n") + 1:].index(",") + 1
    (tmp_path / name).write_text(text[:i] + "X" + text[i:], encoding="utf-8")
    monkeypatch.setattr(group02, "REPO_DATA", tmp_path)
    r = _fresh(task_id)
    assert r.status == FAIL
    bad = [c.name for c in r.checks if not c.passed]
    assert bad == [f"port input spine_ref/data/{name} equals the published one"], bad


def test_a_missing_published_table_is_an_error_not_a_fallback(monkeypatch, tmp_path):
    """Before issue 17 a missing ../shared/data made 2.1 take the port's own copy as reference
    and say "ok"; now the task is an error naming the table."""
    monkeypatch.setattr(refs, "PUBLISHED_DIR", tmp_path)
    r = _fresh("2.1")
    assert r.status == ERROR and "skeletal_coordinates.csv is missing" in r.message, r.message


# ---------------------------------------------------------------------------------------------
# a fresh clone, nothing beside it
@needs_git
def test_fresh_clone_gives_the_same_report_as_the_checkout(tmp_path, checkout_report):
    """git clone of HEAD into a folder with nothing beside it; verify of the probe's tasks there
    gives the report of this checkout word for word (run on a committed tree: the clone has
    HEAD, the checkout its working tree). Before issue 17: 2.1–2.4 said "../shared/data absent:
    reference = repo copy" in the clone and "reference ../shared/data/…" here."""
    clone = tmp_path / "alone" / "spine_ref"
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(ROOT), str(clone)], check=True)
    assert sorted(p.name for p in clone.parent.iterdir()) == ["spine_ref"]
    text = _verify(clone, clone, tmp_path / "out")
    assert text == checkout_report


# ---------------------------------------------------------------------------------------------
# the wheel carries everything
@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from a copy of this working tree (tracked and new files, not ignored
    ones), so the build writes nothing into the checkout: ``pip wheel --no-deps
    --no-build-isolation`` (≈ 3 s here; ``python -m build`` is not installed and would build an
    sdist first)."""
    d = tmp_path_factory.mktemp("wheel")
    src = d / "src"
    if (ROOT / ".git").exists():
        files = _git("ls-files", "--cached", "--others", "--exclude-standard").splitlines()
    else:
        files = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()
                 and "__pycache__" not in p.parts]
    for rel in files:
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    pr = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                         "-q", "-w", str(d / "dist"), str(src)], capture_output=True, text=True)
    assert pr.returncode == 0, pr.stderr[-3000:]
    (whl,) = (d / "dist").glob("spine_ref-*.whl")
    return whl


def _files_the_harness_reads(probe) -> set[str]:
    """Repository-relative paths the harness reads: what the audited run opened inside the
    repository (tests and the run's own outputs aside), plus every file of the folders its path
    constants name (golden arrays and verification inputs, published tables, the port's
    inputs, Franklin's fixture)."""
    out = {_wheel_name(r) for r in _repo_files_opened(probe, ROOT)}
    for d in (inputs.GOLDEN_DIR, refs.PUBLISHED_DIR, group02.REPO_DATA):
        out |= {_wheel_name(f.relative_to(ROOT).as_posix()) for f in d.iterdir() if f.is_file()}
    out.add(group02.FRANKLIN_XLSX.relative_to(ROOT).as_posix())
    return out


def _repo_files_opened(probe, root: Path) -> list[str]:
    """The files inside ``root`` the audited run opened, as paths relative to ``root``: not the
    tests, nor caches, nor the distribution's own metadata (PKG-INFO, read for `spine-ref
    --version`: the checkout's *.egg-info here, the wheel's *.dist-info there), nor the Python
    installation running the probe — a virtual environment made in the repository's root
    (``python -m venv .venv``, as the README suggests) is inside ``root`` but is the interpreter,
    not harness data (issue 29, item 1: its numpy files were listed as "read by the harness but
    not in the wheel"). A folder holding a ``pyvenv.cfg`` is an environment even when it is not
    the running one."""
    python = [Path(p).resolve() for p in probe["prefixes"] + probe["paths"]]
    out = []
    for p in probe["opened"]:
        q = Path(p)
        if not q.is_relative_to(root) or q.is_relative_to(root / "tests") \
                or "__pycache__" in q.parts or not q.is_file() \
                or any(part.endswith(".egg-info") for part in q.parts):
            continue
        rq = q.resolve()
        if any(rq.is_relative_to(r) and r != root.resolve() for r in python):
            continue
        rel = q.relative_to(root)
        if any((root / Path(*rel.parts[:i]) / "pyvenv.cfg").is_file()
               for i in range(1, len(rel.parts))):
            continue
        out.append(rel.as_posix())
    return sorted(out)


def test_a_venv_in_the_repository_is_not_harness_data(tmp_path):
    """Issue 29, item 1: ``python -m venv .venv`` in the repository's root put .venv/lib/… among
    the files "read by the harness but not in the wheel". The filter drops the running
    installation's files and any folder with a pyvenv.cfg, and keeps a real data file."""
    venv = tmp_path / ".venv"
    (venv / "lib" / "site-packages" / "numpy").mkdir(parents=True)
    (venv / "pyvenv.cfg").write_text("home = /usr/bin\n")
    np_file = venv / "lib" / "site-packages" / "numpy" / "__init__.py"
    np_file.write_text("")
    other = tmp_path / "env2" / "lib"
    other.mkdir(parents=True)
    (other / "x.py").write_text("")
    data = tmp_path / "golden" / "a.npz"
    data.parent.mkdir()
    data.write_bytes(b"x")
    probe = {"opened": [str(np_file), str(other / "x.py"), str(data)], "prefixes": [],
             "paths": [str(tmp_path / "env2")]}
    assert _repo_files_opened(probe, tmp_path) == ["golden/a.npz"]
    # the judge can fail: without the pyvenv.cfg the numpy file counts as the repository's
    (venv / "pyvenv.cfg").unlink()
    assert _repo_files_opened(probe, tmp_path) == [
        ".venv/lib/site-packages/numpy/__init__.py", "golden/a.npz"]


def test_gitignore_ignores_a_venv_in_the_root():
    """The README's ``python -m venv .venv`` must not show up as new files (nor be copied into
    the wheel's build tree, which takes tracked and untracked-not-ignored files)."""
    lines = (ROOT / ".gitignore").read_text(encoding="utf-8").splitlines()
    assert {".venv/", "venv/"} <= set(lines)


def _wheel_name(repo_path: str) -> str:
    """Where a repository file sits in the wheel: golden/ at the repository's top is installed as
    verification_tasks/golden/ (setup.py); everything else keeps its path."""
    return "verification_tasks/" + repo_path if repo_path.startswith("golden/") else repo_path


def test_wheel_carries_every_file_the_harness_reads(wheel, probe):
    """Fails before issue 17: golden/ (the verification inputs and the expected shapes of the
    oracle) was not package data, nor the mutation summary the report reads."""
    names = set(zipfile.ZipFile(wheel).namelist())
    needed = _files_the_harness_reads(probe)
    assert {"verification_tasks/golden/Stateo_Pango_Rand.mat",
            "verification_tasks/references/published/muscle_paths.csv",
            "verification_tasks/mutation_summary.json"} <= needed
    missing = sorted(needed - names)
    assert not missing, f"read by the harness but not in the wheel: {missing}"


def _install(wheel, tmp_path) -> Path:
    site = tmp_path / "site"
    pr = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                         str(site), str(wheel)], capture_output=True, text=True)
    assert pr.returncode == 0, pr.stderr[-3000:]
    return site


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    """The wheel installed once (``pip install --target``) for the tests that only read it."""
    return _install(wheel, tmp_path_factory.mktemp("installed"))


def test_installed_wheel_verifies_from_another_folder_like_the_checkout(installed, tmp_path,
                                                                        checkout_report):
    """``pip install --target`` of the wheel, spine_ref imported from there only, verify run in
    an empty folder elsewhere: the same report as the checkout (before issue 17: "16 error" —
    the verification inputs were not in the distribution). The tasks include 2.2/2.4 (Franklin's
    fixture file) and 4.1 (his conventions): verification_tasks.legacy_fixtures installed."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    assert _verify(installed, elsewhere, elsewhere / "out") == checkout_report


@pytest.mark.slow
def test_installed_wheel_full_verify_equals_the_checkout(wheel, tmp_path):
    """All 33 tasks (≈ 2 × the full verify: minutes): installed wheel vs checkout."""
    site = _install(wheel, tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    a = _verify(site, elsewhere, elsewhere / "out", only=None)
    b = _verify(ROOT, ROOT, tmp_path / "checkout", only=None)
    assert a == b


#: the only top-level packages a wheel install adds (issue 29, item 10): the port and its
#: verification tasks; Franklin's fixtures are verification_tasks.legacy_fixtures, the candidates
#: are not installed
TOP_LEVEL = {"spine_ref", "verification_tasks"}


def _top_level(names) -> set[str]:
    """Top-level import names of a wheel's file list (the .dist-info folder aside)."""
    return {n.split("/")[0].removesuffix(".py") for n in names
            if not n.split("/")[0].endswith(".dist-info")}


def test_the_top_level_rule_can_fail():
    assert _top_level(["spine_ref/__init__.py", "legacy_fixtures/__init__.py", "x.py",
                       "spine_ref-1.dist-info/RECORD"]) == {"spine_ref", "legacy_fixtures", "x"}


def test_wheel_ships_the_sweep_examples_and_no_generic_top_level_package(wheel, installed,
                                                                         tmp_path):
    """Issue 29, item 10: the README's `spine-ref sweep tools/sweeps/….toml` had no file in a
    wheel install, and the wheel installed top-level `candidates` and `legacy_fixtures` packages
    (generic names that can clash with another distribution's). The wheel's top level is
    spine_ref and verification_tasks only, its top_level.txt says so, and an installed wheel finds
    every shipped example by the README's path and by name."""
    zf = zipfile.ZipFile(wheel)
    names = set(zf.namelist())
    examples = sorted(p.name for p in (ROOT / "tools" / "sweeps").glob("*.toml"))
    assert examples and {f"spine_ref/sweeps/{n}" for n in examples} <= names
    assert _top_level(names) == TOP_LEVEL, sorted(_top_level(names))
    (top_txt,) = [n for n in names if n.endswith(".dist-info/top_level.txt")] or [None]
    if top_txt is not None:                     # written by setuptools' bdist_wheel
        assert set(zf.read(top_txt).decode().split()) == TOP_LEVEL
    tops = {p.name for p in installed.iterdir() if not p.name.endswith(".dist-info")}
    assert TOP_LEVEL <= tops <= TOP_LEVEL | {"bin"}, sorted(tops)    # bin/: the console script
    code = ("import sys; from spine_ref.studies.sweep import load_spec\n"
            "for n in sys.argv[1:]:\n"
            "    a, b = load_spec('tools/sweeps/' + n), load_spec(n.removesuffix('.toml'))\n"
            "    print(a.name, a.source == b.source, a.source)\n")
    pr = subprocess.run([sys.executable, "-c", code, *examples], cwd=tmp_path,
                        env=_env(installed), capture_output=True, text=True)
    assert pr.returncode == 0, pr.stderr[-2000:]
    rows = [ln.split() for ln in pr.stdout.splitlines()]
    assert [r[0] + ".toml" for r in rows] == examples, pr.stdout
    assert all(same == "True" and Path(src).is_relative_to(installed) for _, same, src in rows), \
        pr.stdout
