"""Oracle: export everything another implementation needs, and compare its outputs (docs/oracle.md).

``export(dir)`` writes

* ``inputs/`` — every input also as ``.mat`` and ``.json`` (:func:`input_structs`): the random
  draws ``Stateo_Pango_Rand``, the parameter sets ``parameters`` (one struct each, one name in
  every format), the muscle file (M and its sheets as structs of columns) and the load file (E
  of each sheet and the sheets), the shipped spreadsheets themselves, and per task
  ``task_<id>.npz|.mat|.json``: every numeric input the task is evaluated at (states including the
  seeded random ones, activations, tensions, gains, stated postures, test systems); vectors as
  columns;
* ``outputs/task_<id>.npz|.mat|.json`` — spine_ref's outputs, the arrays a candidate must produce;
* ``schema.json`` — per task and array: name, shape, dtype, unit, index order, the input it is
  evaluated at, the legacy convention (machine-readable form of docs/oracle.md);
* ``manifest.json`` (versions, hashes, command) and ``README.md``.

All exported names are valid MATLAB identifiers (:func:`matlab_name`; the registry's names such as
``alpha_normal_58.1_200N`` are mapped deterministically and the map is in ``schema.json``).
``.mat`` files are MATLAB v5 written by scipy (column-major, as MATLAB stores them: an (a, b, c)
array here is ``size(A) == [a b c]`` there, ``A(i,j,k) == A[i-1,j-1,k-1]``). Strings are cell
arrays of char in ``.mat`` and lists in ``.json``.

``compare(dir)`` reads a candidate's ``task_<id>.<npz|mat|json>`` (in ``dir`` or ``dir/outputs``)
and runs each task's independent reference checks on them. Shapes and dtypes are checked against
the schema *before* any value ((n), (1, n) and (n, 1) are accepted for any vector, in every format,
and (1, 1) for a scalar; a matrix is never transposed or reshaped; a JSON ``null`` — jsonencode's
NaN and ±Inf — only where the reference is not finite, :func:`resolve_nulls`); a missing
file is "not provided", anything wrong in a file (unreadable, missing/unknown/ill-shaped/non-numeric
array) fails the task with a one-line reason naming file and array. Expected shapes come from the
golden arrays (``golden/``), so comparing needs neither an export nor a run of
spine_ref's own candidate side.
"""
from __future__ import annotations

import json
import keyword
import re
import shutil
import sys
from pathlib import Path

import numpy as np

from verification_tasks.group15 import CANDIDATE_12_2
from verification_tasks.oracle_inputs import (FRAME, INPUT_NOTES, R_CONVENTION, STATE, declaration,
                                              spec_for, task_inputs)
from verification_tasks.registry import (FAIL, Context, TaskResult, all_tasks, check_bool, evaluate,
                                         thesis_rows)

from ..model import model_parameters as mp
from ..base.errors import SpineRefInputError
from ..base.files import atomic_write, sha256  # noqa: F401  (sha256 re-exported: its old home)
from .golden import golden_path
from ..model.load_forcefile import load_forcefile
from ..model.load_musclefile import sheet_values, load_musclefile
from .taskfiles import (FORMATS, OracleFileError, input_files, inputs_hash,  # noqa: F401
                        load_arrays, resolve_only, save_arrays, save_structs,  # (re-export)
                        task_file_stem, versions)

NOT_PROVIDED = "not provided"
SCHEMA_VERSION = "spine_ref-oracle-schema/2"
MATLAB_NAMELENGTHMAX = 63
#: the vector rule (schema.json conventions, docs/oracle.md)
VECTORS = ("inputs: every vector is written as a column, n-by-1 in .mat and a flat list in .json "
           "(jsondecode gives n-by-1), a scalar 1-by-1; outputs: an array with at most one "
           "dimension not 1 — schema shape [n], [1, n] or [n, 1] — may be written (n), (1, n) or "
           "(n, 1) in every format (jsonencode writes rows and columns alike as a flat list); "
           "a matrix is never reshaped or transposed")
JSON_RULE = ("nested lists, first index outermost (jsondecode/jsonencode order); non-finite "
             "numbers as the strings \"Inf\", \"-Inf\", \"NaN\" (or Python's bare "
             "Infinity/NaN); null — what MATLAB's and Octave's jsonencode write for NaN, Inf and "
             "-Inf alike — is accepted only where the reference value is not finite and stands for "
             "it; a null where the reference is finite fails naming the array and index")


# ---------------------------------------------------------------------------------------------
# names
_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: MATLAB's reserved words (iskeyword): a name equal to one gets a trailing '_'
MATLAB_KEYWORDS = frozenset("break case catch classdef continue else elseif end for function "
                            "global if otherwise parfor persistent return spmd switch try "
                            "while".split())


def matlab_name(name: str) -> str:
    """A valid MATLAB (and Python, JSON) identifier for a registry array name, deterministically:
    ``.`` → ``p`` (decimal point), ``-`` → ``m`` (minus), ``[``/``]`` dropped, any other character
    outside ``[A-Za-z0-9_]`` → ``_``; a leading non-letter gets the prefix ``x``; a MATLAB or
    Python keyword gets a trailing ``_``; at most 63
    characters (MATLAB's namelengthmax). E.g. ``alpha_normal_58.1_200N`` → ``alpha_normal_58p1_200N``,
    ``model_nl_-0.01`` → ``model_nl_m0p01``, ``mass_at_0.1m`` → ``mass_at_0p1m``."""
    s = name.replace(".", "p").replace("-", "m").replace("[", "").replace("]", "")
    s = re.sub(r"[^A-Za-z0-9_]", "_", s)
    if not s or not s[0].isalpha():
        s = "x" + s
    if s in MATLAB_KEYWORDS or keyword.iskeyword(s):
        s += "_"
    if len(s) > MATLAB_NAMELENGTHMAX:
        raise ValueError(f"array name {name!r} maps to {s!r}, longer than MATLAB's "
                         f"{MATLAB_NAMELENGTHMAX} characters")
    assert _IDENT.match(s)
    return s


def name_map(names) -> dict[str, str]:
    """registry name → MATLAB name for one file's arrays; a collision is an error."""
    out = {n: matlab_name(n) for n in names}
    inv: dict[str, str] = {}
    for n, m in out.items():
        if m in inv:
            raise ValueError(f"array names {inv[m]!r} and {n!r} both map to {m!r}")
        inv[m] = n
    return out


# ---------------------------------------------------------------------------------------------
# the inputs besides the task files
def parameter_sets() -> dict[str, dict]:
    """The parameter sets by their one exported name (:func:`matlab_name` of the registry name:
    ``lordosis_normal_58.1`` → ``lordosis_normal_58p1``, in .json and .mat alike); each a flat
    struct of numbers, ``Lord_Angs`` a 7-vector (deg), and ``registry_name`` the name spine_ref's
    command line uses (``spine-ref run --case normal_58.1``)."""
    sets = {name: fn() for name, fn in mp.PRESETS.items()}
    for case in mp.lordosis_cases():
        sets[f"lordosis_{case}"] = mp.lordosis_case(case)
    out = {}
    for k, v in name_map(sets).items():
        d = sets[k].as_dict()
        d.pop("name")
        out[v] = {kk: np.asarray(vv, dtype=float) for kk, vv in d.items()}
        out[v]["registry_name"] = k
    return out


def sheet_table(path: Path, sheet: str) -> dict[str, np.ndarray]:
    """One spreadsheet sheet as a table: header cell → column (a column of numbers as float64,
    any other column as strings with blank cells ''), rows in sheet order, blank rows dropped."""
    rows = [r for r in sheet_values(Path(path), sheet)]
    header = [str(h).strip() for h in rows[0]]
    body = [r for r in rows[1:] if any(c is not None and str(c).strip() != "" for c in r)]
    table = {}
    for j, h in enumerate(header):
        if not h:
            continue
        col = [r[j] if j < len(r) else None for r in body]
        numeric = all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in col)
        table[matlab_name(h)] = (np.array(col, dtype=float) if numeric and col
                                 else np.array(["" if c is None else str(c) for c in col]))
    return table


def input_structs() -> dict[str, dict]:
    """The inputs other than the task files, as named arrays and structs, written as .mat and
    .json beside the original files (docs/oracle.md "The export"): the random draws, the
    parameter sets, the muscle file (M and its two sheets) and the load file (E of each sheet and
    the sheets)."""
    files = input_files()
    st = load_arrays(files["Stateo_Pango_Rand.mat"])
    mf_path, lf_path = files["musclefile_Cholewicki.xlsx"], files["LoadLift.xlsx"]
    mf = load_musclefile(mf_path)
    dead, follower = load_forcefile(lf_path, "LoadLift"), load_forcefile(lf_path, "LoadLift_follower")
    return {
        "Stateo_Pango_Rand": {k: (v.ravel() if v.size > 1 else v.reshape(())) for k, v in st.items()},
        "parameters": parameter_sets(),
        "musclefile_Cholewicki": {"M": mf.M, "muscle_names": np.array(mf.names),
                                  "paths": sheet_table(mf_path, "paths"),
                                  "coordinates": sheet_table(mf_path, "coordinates")},
        "LoadLift": {"E": dead.E, "E_follower": follower.E,
                     "LoadLift": sheet_table(lf_path, "LoadLift"),
                     "LoadLift_follower": sheet_table(lf_path, "LoadLift_follower")},
    }


def input_file_schema() -> dict:
    """schema.json "input_files": per file stem, its formats and every array (shape, dtype, what
    it is) and struct (its fields' shapes) — from the very content :func:`input_structs` writes."""
    def entry(v):
        a = np.asarray(v)
        return {"shape": list(a.shape), "dtype": "string" if a.dtype.kind == "U" else a.dtype.name}
    out = {}
    for stem, content in input_structs().items():
        arrays, structs = {}, {}
        for k, v in content.items():
            if isinstance(v, dict):
                structs[k] = {kk: entry(vv) for kk, vv in v.items()}
            else:
                arrays[k] = entry(v)
        out[stem] = {"formats": ["mat", "json"] + (["xlsx"] if stem in ("musclefile_Cholewicki",
                                                                          "LoadLift") else []),
                     "what": INPUT_NOTES[stem]["what"],
                     "arrays": {k: {**e, "description": INPUT_NOTES[stem].get(k, "")}
                                for k, e in arrays.items()},
                     "structs": {k: {"description": INPUT_NOTES[stem].get(k, ""), "fields": f}
                                 for k, f in structs.items()}}
    return out


# ---------------------------------------------------------------------------------------------
# expected arrays and the shape/dtype rules
def _kind(dtype) -> str:
    if isinstance(dtype, str) and dtype == "string":
        return "string"
    k = np.dtype(dtype).kind
    return {"U": "string", "S": "string", "b": "bool", "i": "integer", "u": "integer",
            "f": "float", "c": "complex"}.get(k, "other")


def expected_arrays(task_id: str) -> dict[str, tuple[tuple, str]]:
    """registry name → (shape, dtype name) of the task's outputs, from its golden array file."""
    p = golden_path(task_id)
    if not p.exists():
        raise SpineRefInputError(f"no golden file for task {task_id}: cannot know the expected "
                                 "arrays (run `spine-ref golden --regenerate --only "
                                 f"{task_id}`)", file=str(p))
    return {k: (tuple(v.shape), "string" if v.dtype.kind == "U" else v.dtype.name)
            for k, v in load_arrays(p).items()}


def is_vector_shape(shape: tuple) -> bool:
    """A vector in MATLAB's sense: at most two dimensions, at most one of them not 1 — numpy's
    (n,), (1, n) and (n, 1), and the scalar shapes."""
    return len(shape) <= 2 and sum(1 for d in shape if d != 1) <= 1


def golden_values(task_id: str) -> dict[str, np.ndarray]:
    """registry name → the golden array of the task (what the export wrote to outputs/)."""
    return load_arrays(golden_path(task_id))


def _matlab_shapes(shape: tuple) -> list[tuple]:
    """The shapes accepted for an expected numpy array of ``shape``: itself; for a vector
    (:func:`is_vector_shape`: (n,), (1, n), (n, 1)) any of the three with the same n — what
    MATLAB writes to .mat (always 2-D), what jsonencode writes (a 1-by-n or n-by-1 matrix alike as
    a flat list) — and for a scalar also () and (1,); beyond 2-D trailing singleton dimensions
    dropped (MATLAB drops them). A matrix (two dimensions not 1) is never reshaped."""
    out = [tuple(shape)]
    if is_vector_shape(tuple(shape)):
        n = int(np.prod(shape)) if len(shape) else 1
        out += [(n,), (1, n), (n, 1)] + ([(), (1, 1)] if n == 1 else [])
    else:
        s = list(shape)
        while len(s) > 2 and s[-1] == 1:
            s.pop()
            out.append(tuple(s))
    return list(dict.fromkeys(out))


def resolve_nulls(name: str, value, nulls, reference, where: str):
    """A candidate JSON array with ``null`` entries against the reference array (the golden,
    same shape): MATLAB's and Octave's jsonencode write NaN, +Inf and -Inf all as ``null``, so a
    null is *accepted where the reference is not finite* and stands for the reference's own
    non-finite value there (the kind is the only thing the file cannot say); a null where the
    reference is finite is an error naming the array and the first such index (1-based, as in
    MATLAB). ``value`` is already conformed to the reference's shape, ``nulls`` the file's null
    mask (any layout of the same size, reshaped like the value). Returns (array, problem)."""
    v = np.asarray(value, dtype=float)
    nulls = np.asarray(nulls, dtype=bool).reshape(v.shape)
    ref = np.asarray(reference, dtype=float).reshape(v.shape)
    bad = nulls & np.isfinite(ref)
    if bad.any():
        i = tuple(int(j) + 1 for j in np.argwhere(bad)[0])
        return None, (f"{where}: array '{name}' has null at index {i} (1-based) where the "
                      f"reference is finite ({int(bad.sum())} such entries; jsonencode writes "
                      "NaN and ±Inf as null — write .mat to keep them)")
    out = v.copy()
    out[nulls] = ref[nulls]
    return out, ""


def conform(name: str, value, shape: tuple, dtype: str, where: str):
    """The candidate array reshaped to ``shape`` if it is one of the accepted layouts, else a
    one-line problem ``(None, message)``. Never transposes, never reshapes (18, 6) into (6, 18)."""
    v = np.asarray(value)
    want = _kind(dtype)
    got = _kind(v.dtype)
    if want == "string":
        if got != "string":
            return None, f"{where}: array '{name}' has dtype {v.dtype}, expected strings"
        v = np.char.rstrip(v.astype(str))
    elif want in ("float", "integer", "bool"):
        if got not in ("float", "integer", "bool"):
            return None, (f"{where}: array '{name}' has dtype {v.dtype} ({got}), expected "
                          f"{dtype} (real numbers)")
        if want == "bool" and not np.all(np.isin(v, (0, 1))):
            return None, f"{where}: array '{name}' must be logical (0/1), got other values"
        v = v.astype(bool) if want == "bool" else v.astype(float)
    if v.shape not in _matlab_shapes(shape):
        return None, (f"{where}: array '{name}' has shape {v.shape}, expected {shape}"
                      + (" (transposed?)" if v.shape == tuple(reversed(shape)) and len(shape) > 1
                         else "") + "; not reshaped")
    return v.reshape(shape), ""


# ---------------------------------------------------------------------------------------------
# export
def schema_entry(task, outputs: dict, inputs: dict) -> dict:
    d = declaration(task.id)
    arrays = {}
    for legacy, m in name_map(outputs).items():
        v = np.asarray(outputs[legacy])
        s = spec_for(task.id, legacy)
        if s is None:
            raise ValueError(f"task {task.id}: output '{legacy}' has no ArraySpec in "
                             "verification_tasks/oracle_inputs.py")
        arrays[m] = {"registry_name": legacy, "shape": list(v.shape), "dtype": v.dtype.name
                     if v.dtype.kind != "U" else "string", "unit": s.unit, "index": s.index,
                     "evaluated_at": s.at, "convention": s.convention,
                     "description": s.description}
    ins = {}
    for legacy, m in name_map(inputs).items():
        v = np.asarray(inputs[legacy])
        ins[m] = {"registry_name": legacy, "shape": list(v.shape),
                  "dtype": v.dtype.name if v.dtype.kind != "U" else "string"}
    th = task.thesis
    return {"file": task_file_stem(task.id), "purpose": th.get("purpose", ""),
            "matlab_files": th.get("matlab_files", ""), "variables": th.get("variables", ""),
            "parameter_set": d.parameter_set, "what": d.what, "reference": task.reference,
            "inputs": ins, "arrays": arrays}


def export(directory, *, only=None, formats=FORMATS, progress=print) -> Path:
    """Write inputs, spine_ref's outputs and the schema for every implemented task (or ``only``)."""
    only = resolve_only(only)
    bad = [f for f in formats if f not in FORMATS]
    if bad:
        raise SpineRefInputError(f"unknown format(s) {bad}; use {FORMATS}", parameter="formats")
    d = Path(directory)
    (d / "inputs").mkdir(parents=True, exist_ok=True)
    (d / "outputs").mkdir(parents=True, exist_ok=True)
    for name, p in input_files().items():
        shutil.copyfile(p, d / "inputs" / name)
    for stem, content in input_structs().items():
        for fmt in ("mat", "json"):
            save_structs(d / "inputs" / f"{stem}.{fmt}", content, fmt)
    ctx = Context()
    schema_tasks = {}
    tasks = [t for t in all_tasks() if t.implemented and (only is None or t.id in only)]
    for i, t in enumerate(tasks, 1):
        progress(f"[{i}/{len(tasks)}] exporting task {t.id}")
        out = {k: np.asarray(v) for k, v in t.outputs_fn(ctx).items()}
        ins = task_inputs(t.id, ctx)
        schema_tasks[t.id] = schema_entry(t, out, ins)
        omap, imap = name_map(out), name_map(ins)
        for fmt in formats:
            save_arrays(d / "outputs" / f"{task_file_stem(t.id)}.{fmt}",
                        {omap[k]: v for k, v in out.items()}, fmt)
            save_arrays(d / "inputs" / f"{task_file_stem(t.id)}.{fmt}",
                        {imap[k]: v for k, v in ins.items()}, fmt)
    schema = {
        "schema": SCHEMA_VERSION,
        "conventions": {"frame": FRAME, "state": STATE, "rotation": R_CONVENTION,
                        "units": "SI (m, kg, N, N m, s, rad) unless the array's unit says otherwise",
                        "index_order": "0-based, row-major as written; MATLAB A(i,j,k) = "
                                       "A[i-1,j-1,k-1] with size(A) = shape",
                        "names": "valid MATLAB identifiers: '.' -> 'p', '-' -> 'm', other "
                                 "invalid characters -> '_', leading non-letter prefixed 'x'; "
                                 "registry_name gives the original",
                        "vectors": VECTORS,
                        "strings": "cell arrays of char (.mat), lists of strings (.json)",
                        "json": JSON_RULE},
        "files": {"inputs": "inputs/task_<id>.{npz,mat,json} (id with '.' -> '_')",
                  "outputs": "write outputs/task_<id>.{npz,mat,json} (one format per task)"},
        "parameter_sets": {"files": "inputs/parameters.mat and inputs/parameters.json (the same "
                                    "structs under the same names)",
                           "names": {v["registry_name"]: k for k, v in parameter_sets().items()},
                           "lordosis_case": "a task's lordosis_case input C is the set "
                                            "matlab_name('lordosis_' + C), e.g. normal_58.1 -> "
                                            "lordosis_normal_58p1"},
        "input_files": input_file_schema(),
        "tasks": schema_tasks,
    }
    atomic_write(d / "schema.json", lambda p: p.write_text(json.dumps(schema, indent=1),
                                                           encoding="utf-8"))
    manifest = {"command": " ".join(["spine-ref"] + sys.argv[1:]) if sys.argv else "spine-ref oracle export",
                "versions": versions(), "inputs_sha256": inputs_hash(),
                "tasks": {tid: {k: v["shape"] for k, v in e["arrays"].items()}
                          for tid, e in schema_tasks.items()},
                "schema": "schema.json", "docs": "docs/oracle.md of the spine_ref repository"}
    atomic_write(d / "manifest.json", lambda p: p.write_text(json.dumps(manifest, indent=2),
                                                             encoding="utf-8"))
    atomic_write(d / "README.md", lambda p: p.write_text(_README.format(n=len(schema_tasks)),
                                                         encoding="utf-8"))
    return d


# ---------------------------------------------------------------------------------------------
# compare
def candidate_base(directory) -> Path:
    d = Path(directory)
    if not d.exists():
        raise SpineRefInputError("candidate directory does not exist", file=str(d))
    if not d.is_dir():
        raise SpineRefInputError("candidate path is not a directory", file=str(d))
    return d / "outputs" if (d / "outputs").is_dir() else d


def task_files(base: Path, task_id: str) -> list[Path]:
    stem = task_file_stem(task_id)
    return [base / f"{stem}.{ext}" for ext in FORMATS if (base / f"{stem}.{ext}").is_file()]


def read_candidate(task_id: str, files: list[Path]) -> tuple[dict | None, list[str]]:
    """The candidate's arrays for one task under their registry names, conformed to the expected
    shapes, or (None, problems). Several formats of one task must hold the same arrays."""
    expected = expected_arrays(task_id)
    mnames = name_map(expected)
    by_matlab = {m: k for k, m in mnames.items()}
    loaded, problems = [], []
    for f in files:
        try:
            raw = load_arrays(f)
        except OracleFileError as exc:
            problems.append(str(exc))
            continue
        arrays, probs = {}, []
        for name, value in raw.items():
            legacy = by_matlab.get(name)
            if legacy is None:
                hint = f" (did you mean '{mnames[name]}'?)" if name in mnames else ""
                probs.append(f"{f.name}: unknown array '{name}'{hint}")
                continue
            v, why = conform(name, value, *expected[legacy], where=f.name)
            if not why and getattr(value, "nulls", None) is not None:
                v, why = resolve_nulls(name, v, value.nulls, golden_values(task_id)[legacy],
                                       f.name)
            if why:
                probs.append(why)
            else:
                arrays[legacy] = v
        for legacy in expected:
            if mnames[legacy] not in raw:
                probs.append(f"{f.name}: missing array '{mnames[legacy]}' "
                             f"(shape {expected[legacy][0]})")
        problems += probs
        if not probs:
            loaded.append((f, arrays))
    if len(loaded) > 1:
        (f0, a0) = loaded[0]
        for f1, a1 in loaded[1:]:
            for k in a0:
                same = (np.array_equal(a0[k], a1[k]) if a0[k].dtype.kind == "U"
                        else np.array_equal(a0[k], a1[k], equal_nan=True))
                if not same:
                    problems.append(f"{f0.name} and {f1.name} disagree on array '{mnames[k]}' "
                                    "(keep one format per task)")
    if problems:
        return None, problems
    return loaded[0][1], []


#: how far beyond the reference's magnitude a candidate's entry may lie before the checks are not
#: run on it: 1e6 × max(1, max|reference array|). No correct implementation is within a factor
#: 1e6 of that (every tolerance of every task is ≤ 1e−1 relative); the gate keeps squares and
#: products of the checks finite (1e300² overflows: 12.1's SVD, 15.1's eigensolvers).
PLAUSIBLE_FACTOR = 1e6
#: arrays whose value may legitimately be non-finite where spine_ref's is finite: the trunk's τm
#: (∞ delay-independent, 0 unstable at zero delay), ω_c (NaN then, docs/model.md §9) and the slope
#: of a run not made — 15.1 recomputes them at the candidate's own optimum and judges there
NONFINITE_ALLOWED = {"15.1": ("model_tau_m", "model_omega_c", "model_slope_099")}


def plausibility(task_id: str, arrays: dict, names: dict) -> list[str]:
    """One-line problems of candidate arrays the checks cannot meaningfully run on: a NaN or ±Inf
    where the reference (golden) array is finite, or an entry beyond PLAUSIBLE_FACTOR ×
    max(1, max|reference|). Both are wrong answers anyway; the gate turns what would be an
    exception deep in a check (zero-norm quaternions, an SVD that does not converge, an
    eigensolver on infs, OpenSim integrating a garbage model) into a reason."""
    gold = golden_values(task_id)
    out = []
    for k, v in arrays.items():
        if v.dtype.kind not in "fc" or k not in gold:
            continue
        g = np.asarray(gold[k], dtype=float).reshape(v.shape)
        bad = ~np.isfinite(v) & np.isfinite(g)
        if k in NONFINITE_ALLOWED.get(task_id, ()):
            bad[:] = False
        if bad.any():
            i = tuple(int(j) + 1 for j in np.argwhere(bad)[0])
            out.append(f"array '{names.get(k, k)}' has {v[tuple(j - 1 for j in i)]!r} at index {i} "
                       f"(1-based) where the reference is finite ({int(bad.sum())} such entries)")
            continue
        fin = np.isfinite(g)
        lim = PLAUSIBLE_FACTOR * max(1.0, float(np.max(np.abs(g[fin]), initial=0.0)))
        big = np.isfinite(v) & (np.abs(v) > lim)
        if big.any():
            i = tuple(int(j) + 1 for j in np.argwhere(big)[0])
            out.append(f"array '{names.get(k, k)}' has {float(v[tuple(j - 1 for j in i)]):.3g} at "
                       f"index {i} (1-based), beyond {PLAUSIBLE_FACTOR:g} × max(1, max|reference|)"
                       f" = {lim:.3g}: not compared")
    return out


def candidate_12_2(base: Path):
    """The candidate's task 12.2 arrays (its optima), which 15.1's trunk checks recompute τm, ω_c
    and the roots at — or a one-line reason why there are none (docs/oracle.md, 15.1)."""
    files = task_files(base, "12.2")
    if not files:
        return ("15.1's trunk numbers are checked at the candidate's own optima: provide "
                f"{task_file_stem('12.2')}.npz/.mat/.json (task 12.2's α) beside it")
    arrays, problems = read_candidate("12.2", files)
    if problems:
        return f"the candidate's 12.2 file is not usable: {problems[0]}"
    return arrays


def compare(directory, *, only=None, progress=print, ctx=None):
    """Run every task's checks on another implementation's outputs in ``directory``; returns one
    :class:`~verification_tasks.registry.TaskResult` per requested task. A task without a file is
    ``"not provided"``; a file with any problem fails its task (the checks say which file, array)."""

    only = resolve_only(only)
    base = candidate_base(directory)
    ctx = ctx or Context()
    results = []
    tasks = [t for t in all_tasks() if only is None or t.id in only]
    for i, t in enumerate(tasks, 1):
        progress(f"[{i}/{len(tasks)}] comparing task {t.id}")
        files = task_files(base, t.id)
        if not files:
            stem = task_file_stem(t.id)
            results.append(TaskResult(t.id, NOT_PROVIDED,
                                      message=f"no {stem}.npz/.mat/.json in {base}"))
            continue
        if not t.implemented:
            results.append(evaluate(t, ctx))
            continue
        arrays, problems = read_candidate(t.id, files)
        if not problems:
            problems = non_finite_problems(t.id, arrays)
        if problems:
            checks = [check_bool(p, False) for p in problems]
            results.append(TaskResult(t.id, FAIL, checks, message="\n".join(problems)))
            continue
        implausible = plausibility(t.id, arrays, name_map(arrays))
        if implausible:
            checks = [check_bool(p, False) for p in implausible]
            results.append(TaskResult(t.id, FAIL, checks, message="\n".join(implausible)))
            continue
        if t.id == "15.1":                       # its trunk part reads the candidate's optima
            ctx.memo(CANDIDATE_12_2, lambda: candidate_12_2(base))
        # a candidate's zeros or extremes may divide by zero inside a reference formula: the
        # result is a NaN/Inf error, which fails its check with the reason — not a warning
        # turned exception (pytest's filterwarnings=error) or a crash
        with np.errstate(all="ignore"):
            res = evaluate(t, ctx, arrays, names=name_map(arrays))   # details name its arrays
        res.message = (res.message + f"\ncandidate file(s): {', '.join(f.name for f in files)}").strip()
        results.append(res)
    return results


def non_finite_problems(task_id: str, arrays: dict) -> list[str]:
    """A NaN or ±Inf in a candidate array where the golden (the expected output) is finite: one
    line naming the array, the first such index (1-based, as in MATLAB) and how many there are.
    Found before the task's checks run, which reported it as "error inf" with no place and let
    numpy warn on stderr (issue 29, item 7)."""
    gold = golden_values(task_id)
    mnames = name_map(arrays)
    out = []
    for k, v in arrays.items():
        v = np.asarray(v)
        if v.dtype.kind not in "fc" or k not in gold:
            continue
        g = np.asarray(gold[k])
        if g.shape != v.shape or g.dtype.kind not in "fcib":
            continue
        bad = ~np.isfinite(v) & np.isfinite(g.astype(complex))
        if bad.any():
            i = tuple(int(j) + 1 for j in np.argwhere(bad)[0])
            first = v[tuple(j - 1 for j in i)]
            out.append(f"array '{mnames[k]}' has {first} at index {i} (1-based) where the "
                       f"reference is finite ({int(bad.sum())} such entries of {v.size})")
    return out


def stray_files(directory) -> list[str]:
    """Files in the candidate directory that look like task files but belong to no thesis task
    or have another extension (e.g. ``task_4_l.mat``, ``task_4_1.txt``): reported, never read."""
    base = candidate_base(directory)
    known = {f"{task_file_stem(t)}.{e}" for t in thesis_rows() for e in FORMATS}
    return sorted(p.name for p in base.glob("task_*") if p.is_file() and p.name not in known)


def verdict(results, *, allow_missing: bool = False) -> tuple[int, str]:
    """Exit status and the one-line summary of a comparison: 0 only if every requested task
    passed (with ``allow_missing``: every provided one, and at least one was provided)."""
    provided = [r for r in results if r.status != NOT_PROVIDED]
    missing = [r for r in results if r.status == NOT_PROVIDED]
    passed = [r for r in provided if r.ok]
    failed = [r for r in provided if not r.ok]
    line = (f"{len(results)} tasks: {len(passed)} passed, {len(failed)} failed, "
            f"{len(missing)} not provided")
    if allow_missing:
        line += " (--allow-missing: partial candidate, not-provided tasks not counted)"
    ok = not failed and provided and (allow_missing or not missing)
    return (0 if ok else 1), line


_README = """# spine_ref oracle export

Reference inputs and outputs of the 18-DOF trunk model for {n} verification tasks.

* `schema.json` — per task: the parameter set, what to compute, the inputs
  (`inputs/task_<id>.*`) and every output array with shape, dtype, unit, index order, the input
  it is evaluated at and the legacy convention. docs/oracle.md of the spine_ref repository explains
  it in prose.
* `inputs/` — every input as `.mat` and `.json` (schema.json "input_files" lists their arrays
  and structs): `Stateo_Pango_Rand` (Stateo 36x1, Pango 18x1), `parameters` (the parameter sets,
  one struct each, the same name in both formats), `musclefile_Cholewicki` (M 90x35 and the two
  sheets as structs of columns; also the original `.xlsx`), `LoadLift` (E and E_follower 1x9 and
  the two sheets; also the original `.xlsx`), and `task_<id>.npz|.mat|.json` with every input of
  that task. Vectors are columns (n-by-1). From Octave read `.mat` (`load`): its jsondecode
  rounds about one double in ten by one ulp.
* `outputs/` — spine_ref's outputs `task_<id>.npz|.mat|.json`, exactly what a candidate writes.

Conventions: N axis 1 right, 2 anterior, 3 up; bodies 0 = thorax/cervical, 1..5 = L1..L5,
6 = pelvis; x = [theta; theta_dot]; R_b maps body coordinates into N,
R_b = R1(lambda_b + q1) R2(q2) R3(q3) (Franklin stored the transpose); SI units.

Check an implementation: write `task_<id>.mat` (or .npz/.json) with the variables named in
schema.json into a folder and run `spine-ref oracle compare <folder>` (add `--allow-missing`
for a partial candidate).
"""
