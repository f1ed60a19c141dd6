"""Readers shared by the tests that recompute a generated docs region from its run's files
(tests/test_sensitivity_doc.py, tests/test_sensitivity_sobol_doc.py): the region's text, the
per-point results CSV, a printed number, its closeness to a value and the GitHub table after a
header line."""
from __future__ import annotations

import csv
import math
import re
from pathlib import Path


def generated_region(doc: Path, name: str) -> str:
    """The text between ``<!-- generated:NAME:start -->`` and its end marker in ``doc``."""
    m = re.search(rf"<!-- generated:{name}:start -->\n(.*?)<!-- generated:{name}:end -->",
                  doc.read_text(encoding="utf-8"), re.S)
    assert m, f"no generated region {name!r} in {doc.name}"
    return m.group(1)


def csv_rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def num(x: str) -> float:
    """A number as a results file writes it; empty, "None" and "nan" are NaN."""
    return math.nan if x in ("", "None", "nan") else float(x)


def printed_close(printed: str, value: float, rel: float, abs_: float) -> bool:
    """A number printed in a doc (``printed``) is ``value`` to its print precision: within
    rel·|value| + abs_; NaN matches only NaN."""
    p = float(printed)
    if math.isnan(value) or math.isnan(p):
        return math.isnan(value) and math.isnan(p)
    return abs(p - value) <= rel * abs(value) + abs_


def table_after(text: str, header_start: str) -> list[dict]:
    """The GitHub table following the line that starts with ``header_start``: list of dicts."""
    lines = text.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(header_start))
    j = next(k for k in range(i + 1, len(lines)) if lines[k].startswith("|"))
    head = [c.strip() for c in lines[j].strip("|").split("|")]
    out = []
    for ln in lines[j + 2:]:
        if not ln.startswith("|"):
            break
        out.append(dict(zip(head, (c.strip() for c in ln.strip("|").split("|")))))
    return out
