"""Results store of a sweep (DESIGN.md: "a sweep's executor and store are swappable behind one
small interface"). One row per evaluated point — a scenario, or any definition an injected
evaluator understands — keyed by a hash of the definition (a file by its content hash, not its
path), the evaluator and the code version, so a rerun or an interrupted sweep resumes and never computes a point twice.

The interface a store must offer (:class:`ResultStore`) is four methods: ``known(keys)`` (which of
these keys are stored), ``put(row)`` (store one finished row; a key already stored is left alone),
``rows()`` (every stored row as a dict), ``count()``. :class:`SQLiteStore` is the default: one
file, one table ``results``, one row per point with the full definition (JSON, and flattened into
columns on export), code version, status, verdict, one REAL column per scalar result, and the JSON
of the rest. Each ``put`` is its own transaction (an interrupted sweep leaves only whole rows).
Only the process driving the sweep writes; workers return rows to it.
"""
from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sqlite3
from pathlib import Path
from typing import Iterable, Iterator, Protocol

from .. import __version__
from ..base.files import atomic_write

#: modules that cannot change a result (drivers, output, reporting): left out of the code version,
#: so editing a progress message does not invalidate every stored row
_NOT_RESULT_MODULES = frozenset({"cli.py", "studies/sweep.py", "studies/sweepstore.py",
                                 "studies/executor.py", "pipeline/plots.py", "harness/report.py",
                                 "harness/oracle.py", "harness/golden.py", "harness/taskfiles.py",
                                 "studies/sweep_analysis.py", "studies/study_runner.py"})

_CODE_VERSION = None


def code_version() -> str:
    """``<package version>+<sha256[:12]>`` of the source files and data that can change a result
    (every ``spine_ref/**/*.py`` except :data:`_NOT_RESULT_MODULES`, and ``spine_ref/data/*``).
    Content-based, so it works without git and changes with any uncommitted edit."""
    global _CODE_VERSION
    if _CODE_VERSION is None:
        root = Path(__file__).resolve().parents[1]   # the spine_ref package
        h = hashlib.sha256()
        files = sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                       and (p.suffix == ".py" or p.parent.name == "data"))
        for p in files:
            rel = p.relative_to(root).as_posix()
            if rel in _NOT_RESULT_MODULES:
                continue
            h.update(rel.encode() + b"\0" + p.read_bytes() + b"\0")
        _CODE_VERSION = f"{__version__}+{h.hexdigest()[:12]}"
    return _CODE_VERSION


def canonical_json(obj) -> str:
    """JSON with sorted keys and no whitespace; floats in Python's round-trip repr (so two
    definitions hash equal exactly when every value is bit-identical)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def keyed_definition(definition: dict) -> dict:
    """The part of a definition that enters the key: a file named by its location ``X`` whose
    content hash ``X_sha256`` is set (Scenario's ``musclefile``/``forcefile``) is keyed by the
    hash alone, so the same spreadsheet in two checkouts or folders gives the same key and an
    edited one a different key. The stored definition keeps the path (for the user); a
    definition without such files is keyed unchanged (keys of existing stores stay valid)."""
    return {k: v for k, v in definition.items()
            if not (isinstance(definition.get(f"{k}_sha256"), str) and definition[f"{k}_sha256"])}


def point_key(definition: dict, evaluator: str, version: str) -> str:
    """sha256 hex of (definition, evaluator name, code version) — the store's primary key; files
    enter by content hash, not path (:func:`keyed_definition`)."""
    blob = canonical_json({"definition": keyed_definition(definition), "evaluator": evaluator,
                           "code_version": version})
    return hashlib.sha256(blob.encode()).hexdigest()


class ResultStore(Protocol):
    """What the sweep needs of a store (module docstring)."""

    def known(self, keys: Iterable[str]) -> set[str]: ...
    def put(self, row: dict) -> bool: ...
    def rows(self) -> Iterator[dict]: ...
    def count(self) -> int: ...


_FIXED = ("key", "code_version", "evaluator", "sweep", "definition_json", "status", "verdict",
          "result_json", "elapsed_s", "worker", "finished_at", "cpu_s")


class SQLiteStore:
    """SQLite results store (module docstring). ``path``: the .sqlite file (created with its
    folder); ``":memory:"`` for a throw-away store. Scalar columns are added on first use."""

    def __init__(self, path):
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        if self.path != ":memory:":
            self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute(
            "CREATE TABLE IF NOT EXISTS results (key TEXT PRIMARY KEY, code_version TEXT, "
            "evaluator TEXT, sweep TEXT, definition_json TEXT, status TEXT, verdict TEXT, "
            "result_json TEXT, elapsed_s REAL, worker TEXT, finished_at TEXT, cpu_s REAL)")
        self._columns = self._existing_columns()
        if "cpu_s" not in self._columns:   # a store from before cpu_s (issue 20): add it, NULL
            self._db.execute('ALTER TABLE results ADD COLUMN "cpu_s" REAL')
            self._columns = self._existing_columns()

    def _existing_columns(self) -> list[str]:
        return [r[1] for r in self._db.execute("PRAGMA table_info(results)")]

    @property
    def scalar_columns(self) -> list[str]:
        return [c for c in self._columns if c not in _FIXED]

    def known(self, keys) -> set[str]:
        keys = list(keys)
        out = set()
        for i in range(0, len(keys), 500):
            chunk = keys[i:i + 500]
            q = "SELECT key FROM results WHERE key IN (%s)" % ",".join("?" * len(chunk))
            out.update(r[0] for r in self._db.execute(q, chunk))
        return out

    def put(self, row: dict) -> bool:
        """Store ``row`` (keys of :data:`_FIXED` plus ``scalars``: {name: float}). Returns False
        (and changes nothing) when its key is already stored."""
        scalars = dict(row.get("scalars", {}))
        for name in scalars:
            if name not in self._columns:
                if not name.replace("_", "").isalnum():
                    raise ValueError(f"scalar result name {name!r} is not a plain identifier")
                self._db.execute(f'ALTER TABLE results ADD COLUMN "{name}" REAL')
                self._columns = self._existing_columns()
        cols = [c for c in _FIXED if c in row] + list(scalars)
        vals = [row[c] for c in _FIXED if c in row] + [_real(v) for v in scalars.values()]
        q = 'INSERT OR IGNORE INTO results (%s) VALUES (%s)' % (
            ",".join(f'"{c}"' for c in cols), ",".join("?" * len(cols)))
        cur = self._db.execute(q, vals)
        return cur.rowcount == 1

    def rows(self, where: str = "", params=()) -> Iterator[dict]:
        cur = self._db.execute(f"SELECT * FROM results {where}", params)
        names = [d[0] for d in cur.description]
        for r in cur:
            yield dict(zip(names, r))

    def get(self, keys) -> dict[str, dict]:
        keys = list(keys)
        out = {}
        for i in range(0, len(keys), 500):
            chunk = keys[i:i + 500]
            out.update((r["key"], r) for r in self.rows(
                "WHERE key IN (%s)" % ",".join("?" * len(chunk)), chunk))
        return out

    def count(self) -> int:
        return self._db.execute("SELECT COUNT(*) FROM results").fetchone()[0]

    def close(self):
        self._db.close()


def _real(v):
    """A scalar for a REAL column: float, with ±inf kept (SQLite stores them) and NaN as NULL."""
    if v is None:
        return None
    v = float(v)
    return None if math.isnan(v) else v


def flatten(d: dict, prefix: str = "") -> dict:
    """{"readings": {"load_kind": ...}} → {"readings.load_kind": ...} (export columns)."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def atomic_write_csv(path, rows: list[dict], fieldnames=None) -> Path:
    """Write ``rows`` (dicts) to the CSV ``path`` atomically (atomic_write): a header of
    ``fieldnames`` (default: the first row's keys), then one line per row."""
    cols = list(rows[0]) if fieldnames is None else list(fieldnames)

    def w(p):
        with open(p, "w", newline="", encoding="utf-8") as fh:
            wr = csv.DictWriter(fh, fieldnames=cols)
            wr.writeheader()
            wr.writerows(rows)
    atomic_write(path, w)
    return Path(path)


def export_rows(rows: list[dict], path) -> Path:
    """Write stored rows to ``path`` (``.csv``, or ``.parquet`` through pyarrow). Columns: key,
    code version, status, verdict, the scalar results, then the flattened definition
    (``def.<field>``). Written atomically."""
    path = Path(path)
    table = []
    for r in rows:
        base = {k: v for k, v in r.items() if k not in ("definition_json", "result_json")}
        base.update({f"def.{k}": v for k, v in flatten(json.loads(r["definition_json"])).items()})
        table.append(base)
    cols = []
    for r in table:
        cols += [c for c in r if c not in cols]
    if path.suffix == ".parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise RuntimeError("parquet export needs pyarrow (a dependency of spine_ref: "
                               "pip install pyarrow); or export .csv") from None
        atomic_write(path, lambda p: pq.write_table(
            pa.table({c: [r.get(c) for r in table] for c in cols}), str(p)))
        return path

    return atomic_write_csv(path, table, cols)


def open_store(spec) -> ResultStore:
    """A store from a path (``.sqlite``/``.db`` → :class:`SQLiteStore`) or an object offering
    the :class:`ResultStore` methods (returned as is)."""
    if isinstance(spec, (str, os.PathLike)):
        return SQLiteStore(spec)
    return spec
