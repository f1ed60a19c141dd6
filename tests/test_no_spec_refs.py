"""The model's definition is docs/model.md, inside the repository (issue 17): no file of the
package, the harness, the tools, the tests or the docs — and nothing the reports and help texts
print — refers to the shared specification that used to stand outside it (its short name followed
by a section sign, its file name, its path beside the repository, its possessive). References are
"docs/model.md §n". (The patterns are spelled apart below so that this file does not match itself.)

Scope: every file git tracks (every file under the repository root when there is no git), except
the two generated reports VERIFICATION.md and verification_report.xlsx, which the coordinator
regenerates from the sources scanned here; what the report writer prints is checked on a fresh
report of a fast task instead, and so are the CLI's help texts and ``help(spine_ref)``.
"""
from __future__ import annotations

import os
import pydoc
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_S = "SP" + "EC"
FORBIDDEN = [
    re.compile(_S + r"(\.md)?\s*(§|\\u00a7)"),    # name (or file name) + section sign, JSON-escaped too
    re.compile(r"shared/" + _S),                 # the path beside the repository
    re.compile(r"\b" + _S + r"\.md\b"),          # the file name
    re.compile(r"\b" + _S + r"'s\b"),            # the possessive
]
GENERATED_REPORTS = {"VERIFICATION.md", "verification_report.xlsx"}
SKIP_DIRS = {".git", ".hypothesis", "__pycache__", ".pytest_cache", "results"}


def offending_lines(text: str) -> list[str]:
    return [ln.strip() for ln in text.splitlines() if any(p.search(ln) for p in FORBIDDEN)]


def repository_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split("\n")
        files = [ROOT / f for f in out if f]
    except (OSError, subprocess.CalledProcessError):
        files = []
        for d, dirs, names in os.walk(ROOT):
            dirs[:] = [x for x in dirs if x not in SKIP_DIRS and not x.endswith(".egg-info")]
            files += [Path(d) / n for n in names]
    return [f for f in files if f.is_file() and f.name not in GENERATED_REPORTS
            and not set(f.relative_to(ROOT).parts) & SKIP_DIRS]


def test_detector_can_fail():
    bad = ["see # §6", "(#.md §1, §2)", '"# \\u00a75"', "../shared/#.md", "See #.md (shared)",
           "with #'s discs"]
    good = ["see docs/model.md §6", _S + "_VALUES = {", f"spine-ref sweep {_S}.toml",
            "SPECIFIC_TENSION_N_PER_CM2", 'READING_SETS["spec"]']
    assert len(offending_lines("\n".join(s.replace("#", _S) for s in bad))) == len(bad)
    assert offending_lines("\n".join(good)) == []


def test_no_file_refers_to_the_outside_specification():
    hits = []
    for f in repository_files():
        try:
            text = f.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue                              # binary files (xlsx, npz, png …)
        hits += [f"{f.relative_to(ROOT)}: {ln}" for ln in offending_lines(text)]
    assert not hits, ("refer to docs/model.md §n instead (python tools/spec_refs.py --apply "
                      "rewrites them):\n" + "\n".join(hits[:50]))


def test_help_texts_refer_to_docs_model_md():
    import spine_ref

    import argparse

    from spine_ref.cli import build_parser
    texts = [pydoc.render_doc(spine_ref, renderer=pydoc.plaintext)]
    # every help text the command line prints, from its own parser (in process: the same text
    # `spine-ref CMD --help` prints, without nine interpreter start-ups)
    parser = build_parser()
    texts.append(parser.format_help())
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            texts += [sub.format_help() for sub in action.choices.values()]
    assert "docs/model.md" in texts[0], "help(spine_ref) should name the model's definition"
    hits = [ln for t in texts for ln in offending_lines(t)]
    assert not hits, "\n".join(hits)


def test_a_fresh_report_refers_to_docs_model_md(tmp_path):
    """What the report writer prints (title, task rows, references, check names) for fast tasks."""
    openpyxl = pytest.importorskip("openpyxl")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "spine_ref.cli", "verify", "--only", "1.1", "4.1",
                        "12.1", "--out", str(tmp_path)], cwd=tmp_path, capture_output=True,
                       text=True, env=env)
    md = tmp_path / "VERIFICATION.md"
    assert md.is_file(), r.stdout + r.stderr
    texts = [md.read_text(encoding="utf-8"), r.stdout, r.stderr]
    wb = openpyxl.load_workbook(tmp_path / "verification_report.xlsx", read_only=True)
    texts += ["\n".join(str(c) for row in ws.iter_rows(values_only=True) for c in row
                        if c is not None) for ws in wb.worksheets]
    hits = [ln for t in texts for ln in offending_lines(t)]
    assert not hits, "\n".join(hits)


def test_the_rewriter_clears_what_the_detector_finds():
    """tools/spec_refs.py (what the failure message recommends) turns every form the detector
    finds into a docs/model.md reference, and leaves names that merely contain the letters."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("spec_refs", ROOT / "tools" / "spec_refs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    bad = [s.replace("#", _S) for s in
           ["see # §6", "(#.md §1, §2)", '"# \\u00a75"', "../shared/#.md", "See #.md (shared),",
            "with #'s discs", "#'s step", "(#)", "# §2.2/§12"]]
    out = [mod.rewrite(s) for s in bad]
    assert offending_lines("\n".join(bad)) and not offending_lines("\n".join(out)), out
    assert all("docs/model.md" in o for o in out), out
    assert mod.rewrite(f"{_S}_VALUES, {_S}.toml") == f"{_S}_VALUES, {_S}.toml"
