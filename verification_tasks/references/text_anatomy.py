"""Muscle paths read straight from the published transcriptions of Tables A-3/A-4
(``verification_tasks/references/published/*.csv``, not the port's input copies) with the csv
module, in geometric order origin → node1 … → terminal (docs/model.md §3) — no spreadsheet, no M
layout, no spine_ref loader. Used as the independent side of tasks 6.1 and 7.1."""
from __future__ import annotations

import csv

from . import published_table


def _rows(name):
    with published_table(name).open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def coordinates() -> dict[str, tuple[tuple[float, float, float], int]]:
    return {r["point"]: ((float(r["x_m"]), float(r["y_m"]), float(r["z_m"])), int(r["body"]))
            for r in _rows("skeletal_coordinates.csv")}


def paths() -> dict[str, list[tuple[tuple[float, float, float], int]]]:
    """muscle name → [(xyz, body), …] in geometric order."""
    pts = coordinates()
    out = {}
    for r in _rows("muscle_paths.csv"):
        names = [r["origin"]] + [r[f"node{k}"] for k in range(1, 7) if r[f"node{k}"]] + [r["terminal"]]
        out[r["muscle"]] = [pts[n] for n in names]
    return out
