"""Independent references of the verification tasks, and the published tables they check against.

``published/`` holds the thesis's tables as transcribed (README.md there: which table, how it was
transcribed, the checks done); they are the harness's, apart from the port's inputs in
``spine_ref/data`` (the data under test), and ship in the wheel as package data.
"""
from __future__ import annotations

from pathlib import Path

#: the published tables the harness checks against (never the port's own input copies)
PUBLISHED_DIR = Path(__file__).resolve().parent / "published"


def published_table(name: str) -> Path:
    """Path of the published table ``name`` (e.g. ``"muscle_paths.csv"``); a missing table is an
    error naming it (there is no fallback to the data under test)."""
    p = PUBLISHED_DIR / name
    if not p.is_file():
        raise FileNotFoundError(f"published table {name} is missing from {PUBLISHED_DIR}")
    return p
