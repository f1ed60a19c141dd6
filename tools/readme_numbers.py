"""Regenerate the numbers in README.md from real runs, so they cannot drift.

    python tools/readme_numbers.py            # rerun the README's scenario; rewrite its output
                                              # block, its run time and docs/figures/thesis_scenario_*.png
    python tools/readme_numbers.py --check    # rerun and fail (exit 1) if the README's block differs
    python tools/readme_numbers.py --tests    # also time the README's test command and rewrite
                                              # the test-duration line (takes as long as the tests)
    python tools/readme_numbers.py --status   # only rewrite the status line from the committed
                                              # VERIFICATION.md and the validation line from
                                              # VALIDATION.md (no run; after `spine-ref verify`
                                              # or `spine-ref validate`)

The README regions between ``<!-- readme_numbers:NAME -->`` and ``<!-- /readme_numbers:NAME -->``
are owned by this script (NAME = scenario, scenario_time, test_time, status, validation, install_size);
do not edit them by hand. The scenario block is the console output of ``spine-ref run`` for the thesis scenario,
every line as printed — its ``results in`` line with the default ``--out results`` in place of the
temporary folder the script runs in; ``--check`` compares it with a fresh run with the seconds of
the ``timings`` line masked (they change from run to run). The run time is measured wall time of
the same call, rounded to a second. The figures are that run's activations.png, D_t.png and
trunk.png, copied to docs/figures/thesis_scenario_*.png. The status line is the task count and
the verdict categories of VERIFICATION.md's task table (the report ``spine-ref verify`` writes,
spine_ref/harness/report.py), with the task ids of every category other than plain ``pass``; every run of
this script rewrites it (``--check`` also fails when it is stale).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: the README's test command after `python` (and .ci/run's: tests/test_ci_command.py)
TEST_COMMAND = ["pytest", "-q", "-n", "2", "--dist", "loadfile"]
VERIFICATION = ROOT / "VERIFICATION.md"
VALIDATION = ROOT / "VALIDATION.md"
FIGURES = ROOT / "docs" / "figures"
#: the README's scenario command (the thesis scenario, docs/model.md §11)
SCENARIO_ARGS = ["run", "--case", "normal_58.1", "--load", "200", "--q", "20", "--b", "2",
                 "--Gp", "10", "--Gd", "0"]


def _region(text: str, name: str, new: str | None = None):
    pat = re.compile(rf"(<!-- readme_numbers:{name} -->\n?)(.*?)(<!-- /readme_numbers:{name} -->)",
                     re.S)
    m = pat.search(text)
    if m is None:
        raise SystemExit(f"README.md has no region readme_numbers:{name}")
    if new is None:
        return m.group(2)
    return text[:m.start(2)] + new + text[m.end(2):]


def _cells(line: str) -> list[str]:
    """The cells of a markdown table row; ``\\|`` is a pipe inside a cell (spine_ref.harness.report)."""
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]


def verification_verdicts(md: str) -> list[tuple[str, str]]:
    """(task id, verdict) of every row of the task table of a VERIFICATION.md (the first table,
    columns spine_ref.harness.report.COLUMNS), in the report's order. A row that does not split into those
    columns (a ``|`` inside a cell) or a summary line that disagrees with the table is an error."""
    sys.path.insert(0, str(ROOT))
    from spine_ref.harness.report import COLUMNS

    lines = md.splitlines()
    head = next((i for i, ln in enumerate(lines)
                 if ln.startswith("|") and _cells(ln) == COLUMNS),
                None)
    if head is None:
        raise SystemExit("VERIFICATION.md has no task table (header " + " | ".join(COLUMNS) + ")")
    out = []
    for ln in lines[head + 2:]:
        if not ln.startswith("|"):
            break
        cells = _cells(ln)
        if len(cells) != len(COLUMNS):
            raise SystemExit(f"VERIFICATION.md task table: row does not have {len(COLUMNS)} "
                             f"cells: {ln[:80]}")
        out.append((cells[0], cells[COLUMNS.index("verdict")]))
    summary = re.search(r"^(\d+) tasks: (.*)\.$", md, re.M)
    if summary is None or int(summary.group(1)) != len(out):
        raise SystemExit(f"VERIFICATION.md's summary line disagrees with its {len(out)}-row table")
    return out


def status_line(md: str) -> str:
    """The README's status: ``N tasks — n1 verdict1; n2 verdict2 (ids); …`` from VERIFICATION.md,
    categories by decreasing count (as spine_ref.harness.report.status_summary), ids for all but plain pass."""
    by: dict[str, list[str]] = {}
    for task, verdict in verification_verdicts(md):
        by.setdefault(verdict, []).append(task)
    parts = [f"{len(ids)} {v}" + ("" if v == "pass" else f" ({', '.join(ids)})")
             for v, ids in sorted(by.items(), key=lambda kv: -len(kv[1]))]
    return f"{sum(map(len, by.values()))} tasks — " + "; ".join(parts)


def validation_line(md: str) -> str:
    """The README's validation verdict from VALIDATION.md's headline (spine-ref validate)."""
    m = re.search(r"\*\*(\d+) of (\d+) comparisons hold\.\*\*", md)
    if not m:
        raise SystemExit("VALIDATION.md has no headline '**N of M comparisons hold.**'")
    return (f"{m.group(1)} of {m.group(2)} comparisons with in-vivo measurements hold; the "
            "others name their cause")


def install_size(extras=("test",)) -> tuple[float, int]:
    """(GB, number of packages) the installed dependencies of spine_ref occupy — the closure of
    its requirements (with ``extras``) in this environment, summed over each distribution's
    installed files (its RECORD), spine_ref itself and the interpreter not included."""
    from importlib import metadata

    from packaging.requirements import Requirement

    seen, todo, total = set(), [("spine_ref", set(extras))], 0
    while todo:
        name, ex = todo.pop()
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue
        key = dist.metadata["Name"].lower().replace("_", "-")
        if key in seen:
            continue
        seen.add(key)
        if key != "spine-ref":
            base = os.fspath(dist.locate_file(""))
            for f in dist.files or ():
                try:   # one stat per file (is_file() then stat() was two: 4 s for 86 packages)
                    st = os.stat(os.path.join(base, f))
                except OSError:
                    continue
                if stat.S_ISREG(st.st_mode):
                    total += st.st_size
        for r in dist.requires or ():
            req = Requirement(r)
            envs = [{"extra": e} for e in ex] or [{"extra": ""}]
            if req.marker is None or any(req.marker.evaluate(e) for e in envs):
                todo.append((req.name, set(req.extras)))
    return total / 1e9, len(seen) - 1


def run_scenario_cli() -> tuple[str, float, Path]:
    """Console output of the README's scenario command, its wall time (s) and its folder."""
    sys.path.insert(0, str(ROOT))
    from spine_ref.cli import main

    tmp = Path(tempfile.mkdtemp(prefix="readme_numbers-"))
    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = main([*SCENARIO_ARGS, "--out", str(tmp)])
    seconds = time.perf_counter() - t0
    out = buf.getvalue()
    if code != 0:
        raise SystemExit(f"the README's scenario exited {code}:\n{out}")
    folder = Path(next(line.split("results in ", 1)[1] for line in out.splitlines()
                       if line.startswith("results in ")))
    # the README's command writes into the default --out: its line, not the temporary folder
    shown = [f"results in {Path('results') / folder.name}" if line.startswith("results in ")
             else line for line in out.splitlines()]
    return "\n".join(shown) + "\n", seconds, folder


def without_seconds(block: str) -> str:
    """``block`` with the seconds of its ``timings:`` line masked (for ``--check``)."""
    return "\n".join(re.sub(r"\d+(\.\d+)? s\b", "# s", ln) if ln.startswith("  timings:")
                     else ln for ln in block.splitlines())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--tests", action="store_true")
    ap.add_argument("--status", action="store_true")
    args = ap.parse_args(argv)

    sys.path.insert(0, str(ROOT))          # this checkout's spine_ref, not an installed one
    from spine_ref.pipeline.output import atomic_write
    text = README.read_text(encoding="utf-8")
    status = status_line(VERIFICATION.read_text(encoding="utf-8"))
    validation = validation_line(VALIDATION.read_text(encoding="utf-8"))
    if args.status:
        text = _region(_region(text, "status", status), "validation", validation)
        atomic_write(README, lambda p: p.write_text(text, encoding="utf-8"))
        print(f"README.md status: {status}; validation: {validation}")
        return 0
    out, seconds, folder = run_scenario_cli()
    block = f"```\n{out}```\n"
    if args.check:
        stale = [name for name, new in (("scenario", block), ("status", status),
                                        ("validation", validation))
                 if without_seconds(_region(text, name)) != without_seconds(new)]
        if stale:
            print(f"README.md {' and '.join(stale)} stale; run python tools/readme_numbers.py")
            print(block if "scenario" in stale else status)
            return 1
        print("README.md scenario output matches a fresh run; status matches VERIFICATION.md")
        return 0
    text = _region(text, "scenario", block)
    text = _region(text, "status", status)
    text = _region(text, "validation", validation)
    gb, n = install_size()
    text = _region(text, "install_size",
                   f"about {gb:.1f} GB in {n} packages (measured by `python tools/readme_numbers.py`"
                   f" in a Python {platform.python_version()} environment)")
    text = _region(text, "scenario_time",
                   f"≈ {seconds:.0f} s on a {os.cpu_count()}-core {platform.machine()} machine "
                   f"at load average {os.getloadavg()[0]:.0f}; measured by "
                   "`python tools/readme_numbers.py`")
    FIGURES.mkdir(parents=True, exist_ok=True)
    for name in ("activations", "D_t", "trunk"):
        shutil.copyfile(folder / f"{name}.png", FIGURES / f"thesis_scenario_{name}.png")
    shutil.rmtree(folder.parent, ignore_errors=True)
    failed = None
    if args.tests:
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        rc = subprocess.run([sys.executable, "-m", *TEST_COMMAND], cwd=ROOT, check=False).returncode
        line = suite_time_line(rc, time.perf_counter() - t0, load0)
        if line is None:
            failed = rc
        else:
            text = _region(text, "test_time", line)
    atomic_write(README, lambda p: p.write_text(text, encoding="utf-8"))
    print(f"README.md updated (scenario run {seconds:.1f} s)")
    if failed is not None:
        print(f"the test command failed (exit {failed}): the README's test time was not changed")
        return 1
    return 0


def suite_time_line(returncode: int, seconds: float, load: float) -> str | None:
    """The README's test-time sentence for a run of the test command that took ``seconds`` at
    load average ``load``; None when the run failed (a failing run's time is not the suite's)."""
    if returncode != 0:
        return None
    return (f"about {seconds / 60:.1f} minutes (`python -m {' '.join(TEST_COMMAND)}`) on a "
            f"{os.cpu_count()}-core machine at load average {load:.1f} before the run "
            "(measured by `python tools/readme_numbers.py --tests`)")


if __name__ == "__main__":
    sys.exit(main())
