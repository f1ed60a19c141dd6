"""A second, independent reader of the shipped spreadsheets (reference side of tasks 2.5 and 3.2).

It stands in for the legacy loaders (``muscinput.m``, ``forcinput``/``format``) that are not
available. Standard library only, plus defusedxml: the .xlsx is opened as a zip archive and its
SpreadsheetML parts (``xl/workbook.xml``, ``xl/_rels/workbook.xml.rels``, ``xl/sharedStrings.xml``,
``xl/worksheets/*.xml``) are parsed with ``xml.etree`` through ``defusedxml`` (the same expat
parser, refusing entity declarations: no "billion laughs"); no openpyxl, no spine_ref code. A zip
declaring more than :data:`MAX_UNCOMPRESSED` bytes (a zip bomb) is refused before a part is read.
Numbers are ``float()`` of the cell's ``<v>`` text (ECMA-376 Part 1 §18.3.1.4, §18.18.11
ST_CellType).

``read_sheets(path)`` → {sheet name: {(row, col): value}} (1-based); ``legacy_M(path)`` → the
(n, 35) anatomy matrix and ``legacy_E(path, sheet)`` → the (n, 9) force matrix in the layouts of
docs/model.md §3 / §4, built here from the header names of row 1.
"""
from __future__ import annotations

import re
import zipfile

import defusedxml.ElementTree as ET
import numpy as np
from defusedxml import DefusedXmlException

_NS = {"m": "http://schemas.openxmlformats.org/spreadsheetml/2006/main",
       "r": "http://schemas.openxmlformats.org/officeDocument/2006/relationships",
       "pr": "http://schemas.openxmlformats.org/package/2006/relationships"}
_REF = re.compile(r"^([A-Z]+)(\d+)$")


def _col_index(letters: str) -> int:
    n = 0
    for ch in letters:
        n = n * 26 + (ord(ch) - 64)
    return n


def _text(el) -> str:
    # concatenated <t> of a string item (plain or rich text runs)
    return "".join(t.text or "" for t in el.iter(f"{{{_NS['m']}}}t"))


#: the most this reader inflates from one workbook, bytes: the shipped spreadsheets are ~100 KB
#: uncompressed, so 64 MiB refuses only a zip bomb
MAX_UNCOMPRESSED = 64 << 20


def read_sheets(path) -> dict[str, dict[tuple[int, int], object]]:
    """All sheets of an .xlsx as {name: {(row, col): value}} with 1-based row/col; values are
    str, float or bool; empty cells are absent. A zip bomb or an entity declaration is a
    ValueError naming the file."""
    try:
        return _read_sheets(path)
    except DefusedXmlException as exc:
        raise ValueError(f"{path}: XML entity/DTD declarations refused ({type(exc).__name__}: "
                         f"{exc})") from None


def _read_sheets(path):
    with zipfile.ZipFile(path) as z:
        declared = sum(i.file_size for i in z.infolist())
        if declared > MAX_UNCOMPRESSED:
            raise ValueError(f"{path}: declares {declared:,} bytes uncompressed, over the "
                             f"limit of {MAX_UNCOMPRESSED:,} (a zip bomb?)")
        wb = ET.fromstring(z.read("xl/workbook.xml"))
        rels = ET.fromstring(z.read("xl/_rels/workbook.xml.rels"))
        targets = {r.get("Id"): r.get("Target") for r in rels.findall("pr:Relationship", _NS)}
        shared: list[str] = []
        if "xl/sharedStrings.xml" in z.namelist():
            sst = ET.fromstring(z.read("xl/sharedStrings.xml"))
            shared = [_text(si) for si in sst.findall("m:si", _NS)]
        out = {}
        for sh in wb.find("m:sheets", _NS).findall("m:sheet", _NS):
            rid = sh.get(f"{{{_NS['r']}}}id")
            target = targets[rid]
            part = target.lstrip("/") if target.startswith("/") else "xl/" + target
            root = ET.fromstring(z.read(part))
            cells = {}
            for c in root.iter(f"{{{_NS['m']}}}c"):
                m = _REF.match(c.get("r"))
                key = (int(m.group(2)), _col_index(m.group(1)))
                t = c.get("t", "n")
                v = c.find("m:v", _NS)
                if t == "inlineStr":
                    is_ = c.find("m:is", _NS)
                    val = _text(is_) if is_ is not None else ""
                elif v is None or v.text is None:
                    continue
                elif t == "s":
                    val = shared[int(v.text)]
                elif t in ("str", "e"):
                    val = v.text
                elif t == "b":
                    val = v.text.strip() == "1"
                else:
                    val = float(v.text)
                if val == "":
                    continue
                cells[key] = val
            out[sh.get("name")] = cells
    return out


def _table(cells) -> tuple[dict[str, int], list[dict[str, object]]]:
    """Header {name: col} and the data rows (dicts by header) of one sheet, blank rows skipped."""
    header = {str(v).strip(): c for (r, c), v in cells.items() if r == 1}
    nrows = max((r for r, _ in cells), default=1)
    rows = []
    for r in range(2, nrows + 1):
        d = {h: cells.get((r, c)) for h, c in header.items()}
        if any(v is not None for v in d.values()):
            rows.append(d)
    return header, rows


def legacy_M(path, paths_sheet: str = "paths", coordinates_sheet: str = "coordinates"):
    """(names, M) with M (n, 35): [k, (x,y,z,body) × 8 in the order origin, terminal,
    node1..node6, zero padded, PCSA cm², tendon length 0] (docs/model.md §3)."""
    sheets = read_sheets(path)
    _, coord_rows = _table(sheets[coordinates_sheet])
    coords = {d["point"]: (float(d["x_m"]), float(d["y_m"]), float(d["z_m"]), float(d["body"]))
              for d in coord_rows}
    _, path_rows = _table(sheets[paths_sheet])
    names, rows = [], []
    for d in path_rows:
        pts = [d["origin"], d["terminal"]] + [d[f"node{i}"] for i in range(1, 7)
                                              if d.get(f"node{i}") is not None]
        row = [float(len(pts))]
        for p in pts:
            row.extend(coords[p])
        row.extend([0.0] * (4 * (8 - len(pts))))
        row.extend([float(d["pcsa_cm2"]), 0.0])
        names.append(d["muscle"])
        rows.append(row)
    return tuple(names), np.array(rows)


def legacy_E(path, sheet: str = "LoadLift"):
    """(names, magnitudes, kinds, E) with E (n, 9): [2, origin xyz, origin body, terminal xyz,
    terminal body] (docs/model.md §4)."""
    _, rows = _table(read_sheets(path)[sheet])
    names, mags, kinds, E = [], [], [], []
    for d in rows:
        names.append(d["name"])
        mags.append(float(d["magnitude_N"]))
        kinds.append(str(d["kind"]).strip().lower())
        E.append([2.0] + [float(d[f"origin_{c}"]) for c in ("x_m", "y_m", "z_m", "body")]
                 + [float(d[f"terminal_{c}"]) for c in ("x_m", "y_m", "z_m", "body")])
    return tuple(names), np.array(mags), tuple(kinds), np.array(E).reshape(-1, 9)


def coordinates(path, sheet: str = "coordinates"):
    """(names, bodies (p,), xyz (p, 3)) of the coordinates sheet, in row order."""
    _, rows = _table(read_sheets(path)[sheet])
    return (tuple(d["point"] for d in rows), np.array([float(d["body"]) for d in rows]),
            np.array([[float(d[k]) for k in ("x_m", "y_m", "z_m")] for d in rows]))


def paths(path, sheet: str = "paths"):
    """{muscle: (pcsa, (origin, terminal, node1, …))} of the paths sheet."""
    _, rows = _table(read_sheets(path)[sheet])
    return {d["muscle"]: (float(d["pcsa_cm2"]),
                          tuple(d[k] for k in ["origin", "terminal"] + [f"node{i}" for i in
                                                                        range(1, 7)]
                                if d.get(k) is not None))
            for d in rows}
