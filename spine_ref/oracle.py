"""Oracle: export the reference inputs and outputs, and compare another implementation with them.

``export(dir)`` writes

* ``inputs/`` — ``Stateo_Pango_Rand.mat`` (the verification state and angles), the parameter
  sets as JSON, the shipped spreadsheets, and ``README.md`` explaining the conventions;
* ``outputs/task_<id>.npz`` and ``.mat`` — spine_ref's outputs per task, the arrays a candidate
  must produce (same names, shapes and units);
* ``manifest.json`` — versions, hashes, the command.

``compare(dir)`` reads ``outputs/task_<id>.npz`` (or ``.mat``) from another implementation's
directory and runs every task's reference-side checks on them: the report then says, task by
task, how close the candidate came. Golden arrays (``golden/``) use the same format.
"""
from __future__ import annotations

import hashlib
import json
import platform
import shutil
import sys
from importlib import resources
from pathlib import Path

import numpy as np

from .report import atomic_write


def task_file_stem(task_id: str) -> str:
    return "task_" + task_id.replace(".", "_")


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 16), b""):
            h.update(chunk)
    return h.hexdigest()


def versions() -> dict:
    import scipy

    import spine_ref
    out = {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
           "spine_ref": spine_ref.__version__, "machine": platform.machine()}
    for mod in ("sympy", "openpyxl"):
        try:
            out[mod] = __import__(mod).__version__
        except ImportError:
            pass
    return out


def input_files() -> dict[str, Path]:
    from verification_tasks.inputs import MAT_FILE
    data = resources.files("spine_ref").joinpath("data")
    return {"Stateo_Pango_Rand.mat": Path(MAT_FILE),
            "musclefile_Cholewicki.xlsx": Path(str(data.joinpath("musclefile_Cholewicki.xlsx"))),
            "LoadLift.xlsx": Path(str(data.joinpath("LoadLift.xlsx")))}


def inputs_hash() -> str:
    h = hashlib.sha256()
    for name, p in sorted(input_files().items()):
        h.update(name.encode())
        h.update(sha256(p).encode())
    return h.hexdigest()


def save_arrays(path: Path, arrays: dict, fmt: str = "npz"):
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    if fmt == "npz":
        def w(p):
            with open(p, "wb") as fh:
                np.savez(fh, **arrays)
        atomic_write(path, w)
    elif fmt == "mat":
        from scipy.io import savemat
        atomic_write(path, lambda p: savemat(p, arrays, format="5"))
    else:
        raise ValueError(f"format must be npz or mat, got {fmt!r}")


def load_arrays(path: Path) -> dict:
    path = Path(path)
    if path.suffix == ".mat":
        from scipy.io import loadmat
        m = loadmat(path, squeeze_me=False)
        return {k: v for k, v in m.items() if not k.startswith("__")}
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _reshape_like(candidate: dict, reference: dict) -> dict:
    """MATLAB writes vectors as (1, n) or (n, 1) and pads char arrays with blanks: reshape a
    candidate array to the reference's shape when the sizes agree and strip the padding
    (anything else is left for the check to report)."""
    out = {}
    for k, v in candidate.items():
        r = reference.get(k)
        v = np.asarray(v)
        if v.dtype.kind == "U":
            v = np.char.rstrip(v)  # MATLAB char arrays come back padded with blanks
        if r is not None and v.shape != np.shape(r) and v.size == np.size(r):
            v = v.reshape(np.shape(r))
        out[k] = v
    return out


def export(directory, *, only=None, formats=("npz", "mat"), progress=print) -> Path:
    """Write inputs and spine_ref's outputs for every implemented task (or ``only`` those)."""
    from verification_tasks.registry import Context, all_tasks

    from . import model_parameters as mp

    d = Path(directory)
    (d / "inputs").mkdir(parents=True, exist_ok=True)
    (d / "outputs").mkdir(parents=True, exist_ok=True)
    for name, p in input_files().items():
        shutil.copyfile(p, d / "inputs" / name)
    params = {name: fn().as_dict() for name, fn in mp.PRESETS.items()}
    for case in mp.lordosis_cases():
        params[f"lordosis_{case}"] = mp.lordosis_case(case).as_dict()
    atomic_write(d / "inputs" / "parameters.json",
                 lambda p: p.write_text(json.dumps(params, indent=2), encoding="utf-8"))
    ctx = Context()
    written = {}
    tasks = [t for t in all_tasks() if t.implemented and (only is None or t.id in only)]
    for i, t in enumerate(tasks, 1):
        progress(f"[{i}/{len(tasks)}] exporting task {t.id}")
        out = t.outputs_fn(ctx)
        for fmt in formats:
            save_arrays(d / "outputs" / f"{task_file_stem(t.id)}.{fmt}", out, fmt)
        written[t.id] = {k: list(np.shape(v)) for k, v in out.items()}
    manifest = {"command": " ".join(["spine-ref"] + sys.argv[1:]) if sys.argv else "spine-ref oracle export",
                "versions": versions(), "inputs_sha256": inputs_hash(), "tasks": written,
                "conventions": "see inputs/README.md"}
    atomic_write(d / "manifest.json", lambda p: p.write_text(json.dumps(manifest, indent=2), encoding="utf-8"))
    readme = _README.format(n=len(written))
    atomic_write(d / "inputs" / "README.md", lambda p: p.write_text(readme, encoding="utf-8"))
    return d


def candidate_loader(directory):
    """A ``candidate(task)`` callable for :func:`verification_tasks.registry.run_all` reading another
    implementation's ``outputs/task_<id>.npz|.mat``; tasks without a file get ``{}`` (their checks then
    report the missing arrays as failed, so nothing missing passes silently)."""
    d = Path(directory)
    base = d / "outputs" if (d / "outputs").is_dir() else d

    def candidate(t):
        for ext in (".npz", ".mat"):
            p = base / f"{task_file_stem(t.id)}{ext}"
            if p.exists():
                return load_arrays(p)
        return {}
    return candidate


def compare(directory, *, only=None, progress=print):
    """Run every task's checks on another implementation's outputs in ``directory``."""
    from verification_tasks.registry import Context, all_tasks, evaluate

    ctx = Context()
    load = candidate_loader(directory)
    results = []
    tasks = [t for t in all_tasks() if only is None or t.id in only]
    for i, t in enumerate(tasks, 1):
        progress(f"[{i}/{len(tasks)}] comparing task {t.id}")
        if not t.implemented:
            results.append(evaluate(t, ctx))
            continue
        cand = load(t)
        if not cand:
            from verification_tasks.registry import TaskResult
            results.append(TaskResult(t.id, "no candidate outputs",
                                      message=f"{task_file_stem(t.id)}.npz/.mat not found"))
            continue
        ours = ctx.memo(("ours", t.id), lambda t=t: t.outputs_fn(ctx))
        missing = sorted(set(ours) - set(cand))
        res = evaluate(t, ctx, _reshape_like(cand, ours) if not missing else
                       {**_reshape_like(cand, ours), **{k: np.full(np.shape(ours[k]), np.nan) for k in missing}})
        if missing:
            res.message = (res.message + f"\ncandidate lacks arrays: {', '.join(missing)}").strip()
        results.append(res)
    return results


_README = """# spine_ref oracle export

Reference inputs and outputs of the 18-DOF trunk model for {n} verification tasks.

* `Stateo_Pango_Rand.mat`: `Stateo` (36 x 1) state x = [theta; theta_dot], `Pango` (18 x 1) angles,
  drawn once uniformly in (0, 1) with a fixed seed.
* `parameters.json`: parameter sets by legacy name (the tasks use `verification` unless stated).
* `musclefile_Cholewicki.xlsx` (sheet 1 paths, sheet 2 coordinates), `LoadLift.xlsx`.

Conventions: N axis 1 right, 2 anterior, 3 up; bodies 0 = thorax/cervical, 1..5 = L1..L5,
6 = pelvis. theta ordered body 0 (q1,q2,q3) ... body 5, radians, absolute against N.
R_b maps body coordinates into N: R_b = R1(lambda_b + q1) R2(q2) R3(q3) (NOT Franklin's
transposed R3cw R2cw R1cw). Python index order: arrays of shape (..., 7, 3, 3) are indexed
[body, row, col]. Units SI (m, kg, N, N m, s, rad).

To be compared: write your arrays with the same names and shapes to
`outputs/task_<id>.npz` or `.mat` (e.g. `task_4_1.mat` with variables `R`, `dR`, `dRdq`) and run
`spine-ref oracle compare <dir>`; it reruns each task's independent reference checks on your arrays.
"""
