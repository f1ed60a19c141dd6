"""Move docs/sensitivity.md's Sobol section to a larger nested prefix of the wide Sobol run
(issue 28): ``python tools/sobol_switch.py 512``.

The section analyses ``tools/sweeps/wide_sobol_<N>.toml``, the first N base samples of
``wide_sobol_1024_first`` (tools/sweeps/wide_sobol_1024_first.toml), read from the run's store.
When the run has completed a larger power of 2 (``spine-ref sweep
tools/sweeps/wide_sobol_1024_first.toml --store sweeps/wide_sobol_1024.sqlite --analyse-only
--prefix largest`` says which), this script

1. writes ``tools/sweeps/wide_sobol_<new>.toml`` from the current spec (name and n changed,
   nothing else: the factors, base and outputs stay the run's),
2. renames the generated region's markers and the two figure links in docs/sensitivity.md,
3. runs ``tools/sensitivity_showcase.py --spec wide_sobol_<new> --store … --analyse-only``,
4. removes the old N's spec and generated files from git (``git rm``),

and leaves the hand-written findings to be checked: ``python -m pytest
tests/test_sensitivity_sobol_doc.py`` says which no longer hold at the new N.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "sensitivity.md"
SWEEPS = ROOT / "tools" / "sweeps"
STORE = ROOT / "sweeps" / "wide_sobol_1024.sqlite"


def current_n(doc_text: str) -> int:
    """The N of the Sobol region of docs/sensitivity.md (its generated:wide_sobol_<N> marker)."""
    m = re.findall(r"<!-- generated:wide_sobol_(\d+):start -->", doc_text)
    if len(m) != 1:
        raise SystemExit(f"{DOC}: expected one wide_sobol_<N> region, found {len(m)}")
    return int(m[0])


def spec_text(old: str, n_old: int, n_new: int) -> str:
    """The spec of N = n_new from that of n_old: the name line and the design's n line (its
    comment's counts too), nothing else; refused if either line is not there exactly once."""
    k = len(re.findall(r"^\"?[\w.]+\"? = (?:\[|\{)", old.split("[factors]", 1)[1], flags=re.M))
    name_old, name_new = f'name = "wide_sobol_{n_old}"', f'name = "wide_sobol_{n_new}"'
    n_line = re.compile(rf"^n = {n_old}\b.*$", flags=re.M)
    if old.count(name_old) != 1 or len(n_line.findall(old)) != 1:
        raise SystemExit(f"wide_sobol_{n_old}.toml: its name or n line is not as expected")
    new_n = (f"n = {n_new}         # base samples: the first {n_new} of "
             f"tools/sweeps/wide_sobol_1024_first.toml (nested): {n_new} × ({k} + 2) = "
             f"{n_new * (k + 2):,} scenarios".replace(",", " "))
    return n_line.sub(new_n, old.replace(name_old, name_new))


def doc_text(text: str, n_old: int, n_new: int, points_new: int) -> str:
    """docs/sensitivity.md with the region's markers and the two figure links above it moved to
    n_new (the region itself is rewritten by the showcase's analysis)."""
    start, end = (f"<!-- generated:wide_sobol_{n_old}:start -->",
                  f"<!-- generated:wide_sobol_{n_old}:end -->")
    for m in (start, end):
        if text.count(m) != 1:
            raise SystemExit(f"{DOC}: {m!r} is not there exactly once")
    head, rest = text.split(start)
    for a in (f"figures/sensitivity_wide_sobol_{n_old}.png",
              f"figures/sensitivity_wide_sobol_{n_old}_convergence.png"):
        if head.count(a) != 1:
            raise SystemExit(f"{DOC}: {a!r} is not there exactly once above the region")
        head = head.replace(a, a.replace(f"_{n_old}", f"_{n_new}"))
    head, k = re.subn(rf"N = {n_old} \([\d ,]+ points\)\]",
                      f"N = {n_new} ({points_new:,} points)]".replace(",", " "), head)
    if k != 1:
        raise SystemExit(f"{DOC}: the figure caption 'N = {n_old} (… points)' is not there once")
    rest = rest.replace(end, f"<!-- generated:wide_sobol_{n_new}:end -->")
    return head + f"<!-- generated:wide_sobol_{n_new}:start -->" + rest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int, help="the new N (a power of 2 above the current one)")
    ap.add_argument("--store", default=str(STORE))
    args = ap.parse_args(argv)
    text = DOC.read_text(encoding="utf-8")
    n_old = current_n(text)
    if args.n <= n_old or args.n & (args.n - 1):
        raise SystemExit(f"the new N must be a power of 2 above the current {n_old}")
    old_spec = SWEEPS / f"wide_sobol_{n_old}.toml"
    new_spec = SWEEPS / f"wide_sobol_{args.n}.toml"
    new = spec_text(old_spec.read_text(encoding="utf-8"), n_old, args.n)
    new_spec.write_text(new, encoding="utf-8")
    sys.path.insert(0, str(ROOT))
    from spine_ref.studies.sweep import load_spec
    DOC.write_text(doc_text(text, n_old, args.n, load_spec(new_spec).n_points), encoding="utf-8")
    subprocess.run([sys.executable, str(ROOT / "tools" / "sensitivity_showcase.py"), "--spec",
                    f"wide_sobol_{args.n}", "--store", args.store, "--analyse-only"], check=True)
    old = [old_spec] + [ROOT / "docs" / f"sensitivity_wide_sobol_{n_old}_{s}"
                        for s in ("indices.csv", "results.csv", "run.json", "starts.csv")] + [
        ROOT / "docs" / "figures" / f"sensitivity_wide_sobol_{n_old}{s}.png"
        for s in ("", "_convergence", "_tau_m")]
    subprocess.run(["git", "-C", str(ROOT), "rm", "-q", "--ignore-unmatch"]
                   + [str(p) for p in old], check=True)
    print(f"moved the Sobol section from N = {n_old} to N = {args.n}; now check the findings: "
          "python -m pytest tests/test_sensitivity_sobol_doc.py")
    return 0


if __name__ == "__main__":
    sys.exit(main())
