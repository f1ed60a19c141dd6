"""Sweeps and global sensitivity (issue 10): a design over Scenario fields and readings, run in
parallel through an :mod:`executor <spine_ref.executor>` into a resumable
:mod:`store <spine_ref.sweepstore>`, with SALib's indices as the result.

A sweep spec (TOML, ``spine-ref sweep SPEC.toml``; or a dict for :func:`load_spec`)::

    name = "thesis_morris"
    outputs = ["power_W", "muscle_force_N", "tau_m_s", "max_re_lambda", "stable"]  # optional

    [base]                       # Scenario fields (spine_main.Scenario); default: the thesis scenario
    simulate = false
    [base.readings]              # reading fields (spine_ref.readings), or readings = "spec"
    load_kind = "dead"

    [design]
    method = "morris"            # grid | random | lhs | morris | sobol
    n = 20                       # morris trajectories; sobol base samples; random/lhs samples
    levels = 4                   # morris grid levels; grid: points per range factor
    seed = 0

    [factors]                    # Scenario field or nested reading field "readings.<field>"
    q = [5.0, 40.0]                                   # a range (uniform)
    "readings.load_height_m" = [0.15, 0.30]
    n_starts = { bounds = [1, 5], type = "int" }      # rounded to an integer
    "readings.load_kind" = { levels = ["dead", "follower"] }   # categorical

Categorical factors enter SALib as the continuous index u ∈ [0, L) (level ⌊u⌋, L − 1 at the top
end), so Morris and Sobol treat them like any factor.

Each design point becomes one definition (the base with the factor values; for scenarios the
canonical ``Scenario.to_dict()``), keyed by :func:`spine_ref.sweepstore.point_key` (definition,
evaluator, code version). Points already in the store are not computed again; the others run on
the executor and each finished row is stored at once (an interrupted sweep resumes). The results
per output (power W, summed muscle force N, τm s, max Re λ 1/s of the optimum, stable = 1 when the
verdict is "stable") go to SALib: Morris μ*, μ*-confidence and σ; Sobol S1 and ST with confidence
intervals; RBD-FAST S1 for random/LHS designs; a grid gives the table only.

This module defines, designs and runs a sweep; the indices and the outputs folder are
:mod:`spine_ref.sweep_analysis` (re-exported here).
"""
from __future__ import annotations

import itertools
import json
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, field, fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np

from .errors import SpineRefInputError
from .executor import DaskExecutor
from .readings import Readings, get_readings
from .spine_main import Scenario, run_scenario
# what the results say (SALib indices, the outputs folder): spine_ref.sweep_analysis, re-exported
from .sweep_analysis import (analyse, indices_table, morris_partial,  # noqa: F401
                             plot_indices, write_outputs)
from .sweepstore import canonical_json, code_version, open_store, point_key

METHODS = ("grid", "random", "lhs", "morris", "sobol")
#: scalar results of a scenario row (units: W, N, s, 1/s, 1, —, N·m)
SCENARIO_OUTPUTS = ("power_W", "muscle_force_N", "tau_m_s", "max_re_lambda", "stable")


# ------------------------------------------------------------------------------------ spec
@dataclass(frozen=True)
class Factor:
    """One input of the design: ``name`` a Scenario field or ``readings.<field>``; either
    ``bounds`` (lo, hi) with ``type`` "float"/"int", or categorical ``levels``."""

    name: str
    bounds: tuple | None = None
    levels: tuple | None = None
    type: str = "float"

    @property
    def salib_bounds(self) -> list[float]:
        return [0.0, float(len(self.levels))] if self.levels else [float(b) for b in self.bounds]

    def value(self, u: float):
        """The factor's value at design coordinate ``u`` (bounds space, or level index)."""
        if self.levels:
            return self.levels[min(int(math.floor(u)), len(self.levels) - 1)]
        if self.type == "int":
            return int(round(u))
        return float(u)


@dataclass(frozen=True)
class SweepSpec:
    name: str
    base: dict
    factors: tuple[Factor, ...]
    method: str = "morris"
    n: int = 10
    levels: int = 4
    seed: int = 0
    outputs: tuple[str, ...] = SCENARIO_OUTPUTS
    source: str = "<dict>"

    @property
    def problem(self) -> dict:
        """The SALib problem dict."""
        return {"num_vars": len(self.factors), "names": [f.name for f in self.factors],
                "bounds": [f.salib_bounds for f in self.factors]}


def load_spec(spec, *, source: str | None = None) -> SweepSpec:
    """A :class:`SweepSpec` from a TOML file path or a dict (module docstring). Errors name the
    file and the key."""
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        path = Path(spec)
        try:
            import tomllib
        except ImportError:  # Python 3.10
            import tomli as tomllib
        try:
            d = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise SpineRefInputError("no such sweep spec", file=str(path)) from None
        except tomllib.TOMLDecodeError as exc:
            raise SpineRefInputError(f"not valid TOML: {exc}", file=str(path)) from None
        source = str(path)
        d.setdefault("name", path.stem)
    else:
        d = dict(spec)
    src = source or "<dict>"

    def bad(msg, key):
        return SpineRefInputError(msg, file=src, parameter=key)

    known = {"name", "base", "design", "factors", "outputs"}
    if set(d) - known:
        raise bad(f"unknown keys {sorted(set(d) - known)}; known: {sorted(known)}", "spec")
    design = dict(d.get("design", {}))
    method = design.pop("method", "morris")
    if method not in METHODS:
        raise bad(f"must be one of {METHODS}, got {method!r}", "design.method")
    n, levels, seed = design.pop("n", 10), design.pop("levels", 4), design.pop("seed", 0)
    if design:
        raise bad(f"unknown keys {sorted(design)} (n, levels, seed, method)", "design")
    for k, v in (("n", n), ("levels", levels), ("seed", seed)):
        if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "seed" else 1):
            raise bad(f"must be a positive integer, got {v!r}", f"design.{k}")
    factors = []
    raw = d.get("factors", {})
    if not raw:
        raise bad("a sweep needs at least one factor", "factors")
    for name, fv in raw.items():
        key = f"factors.{name}"
        if isinstance(fv, (list, tuple)):
            fv = {"bounds": fv}
        if not isinstance(fv, dict):
            raise bad(f"must be [lo, hi] or a table (bounds/levels/type), got {fv!r}", key)
        extra = set(fv) - {"bounds", "levels", "type"}
        if extra:
            raise bad(f"unknown keys {sorted(extra)}", key)
        if ("bounds" in fv) == ("levels" in fv):
            raise bad("give exactly one of bounds = [lo, hi] or levels = [...]", key)
        typ = fv.get("type", "float")
        if typ not in ("float", "int"):
            raise bad(f"type must be 'float' or 'int', got {typ!r}", key)
        if "bounds" in fv:
            b = fv["bounds"]
            if (len(b) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                       and math.isfinite(x) for x in b) or not b[0] < b[1]):
                raise bad(f"bounds must be two finite numbers lo < hi, got {b!r}", key)
            factors.append(Factor(name, bounds=(float(b[0]), float(b[1])), type=typ))
        else:
            lv = fv["levels"]
            if not isinstance(lv, (list, tuple)) or not lv:
                raise bad(f"levels must be a non-empty list, got {lv!r}", key)
            factors.append(Factor(name, levels=tuple(lv)))
    outputs = tuple(d.get("outputs", SCENARIO_OUTPUTS))
    sp = SweepSpec(name=str(d.get("name", "sweep")), base=dict(d.get("base", {})),
                   factors=tuple(factors), method=method, n=n, levels=levels, seed=seed,
                   outputs=outputs, source=src)
    return sp


# ------------------------------------------------------------------------------------ design
def design_matrix(spec: SweepSpec) -> np.ndarray:
    """The design points (n_points, n_factors) in SALib's coordinates (bounds; level index for
    categorical factors): grid, uniform random, Latin hypercube (SALib), Morris trajectories
    (SALib, ``levels`` grid levels), Sobol/Saltelli (SALib, first and total order)."""
    pr, k = spec.problem, len(spec.factors)
    if spec.method == "grid":
        axes = [np.arange(len(f.levels), dtype=float) if f.levels
                else np.linspace(*f.bounds, spec.levels) for f in spec.factors]
        return np.array(list(itertools.product(*axes)), dtype=float).reshape(-1, k)
    if spec.method == "random":
        rng = np.random.default_rng(spec.seed)
        b = np.array(pr["bounds"])
        return b[:, 0] + (b[:, 1] - b[:, 0]) * rng.random((spec.n, k))
    if spec.method == "lhs":
        from SALib.sample import latin
        return latin.sample(pr, spec.n, seed=spec.seed)
    if spec.method == "morris":
        from SALib.sample import morris
        return morris.sample(pr, spec.n, num_levels=spec.levels, seed=spec.seed)
    from SALib.sample import sobol
    return sobol.sample(pr, spec.n, calc_second_order=False, seed=spec.seed)


def _set_path(d: dict, path: str, value):
    parts = path.split(".")
    for p in parts[:-1]:
        sub = d.get(p)
        if not isinstance(sub, dict):
            sub = {} if sub is None else sub
            d[p] = sub
        d = sub
    d[parts[-1]] = value


def point_definition(spec: SweepSpec, u) -> dict:
    """The definition (before canonicalisation) at design row ``u``."""
    d = json.loads(json.dumps(spec.base))
    if isinstance(d.get("readings"), str) and any(f.name.startswith("readings.")
                                                  for f in spec.factors):
        d["readings"] = {k: v for k, v in get_readings(d["readings"]).to_dict().items()
                         if k != "name"}   # a changed set is no longer the named one
    for f, x in zip(spec.factors, u):
        _set_path(d, f.name, f.value(float(x)))
    return d


# ------------------------------------------------------------------------------------ evaluators
@dataclass(frozen=True)
class Evaluator:
    """What a sweep computes per point: ``fn(definition) -> row`` (run on the workers; a row is
    {"status", "verdict", "scalars": {name: float}, "result": JSON-able}), ``canonical``
    (definition → the canonical definition that is hashed and stored, raising a clear error for a
    bad one) and a ``name`` (part of the key)."""

    name: str
    fn: Callable
    canonical: Callable = None

    def canon(self, d: dict) -> dict:
        return d if self.canonical is None else self.canonical(d)


def canonical_scenario(d: dict) -> dict:
    """``Scenario(**d).to_dict()`` with every float field a float (so 20 and 20.0 hash equal)."""
    d = dict(d)
    rd = d.get("readings")
    if isinstance(rd, dict):
        base = {"name": "sweep"} if "name" not in rd else {}
        d["readings"] = Readings.from_dict({**base, **rd})
    sc = Scenario.from_dict(d)
    out = sc.to_dict()
    for cls, dd in ((Scenario, out), (Readings, out["readings"])):
        for f in fields(cls):
            if f.type == "float" and isinstance(dd[f.name], int) and not isinstance(dd[f.name], bool):
                dd[f.name] = float(dd[f.name])
    return out


def verdict_of(res) -> str:
    """The stability verdict of a ScenarioResult: its ``verdict`` when it has one, else derived
    from the status and the delay margin (same codes)."""
    v = getattr(res, "verdict", None)
    if v:
        return str(v)
    if res.status.startswith("no optimum"):
        return "no_optimum"
    if res.status == "unstable at zero delay":
        return "unstable_at_zero_delay"
    if res.delay is not None and res.delay.below_reflex_limit:
        return "below_reflex_limit"
    if res.status != "ok":
        return res.status.replace(" ", "_")
    return "stable"


def scenario_row(res, elapsed: float | None = None) -> dict:
    """The store row of a ScenarioResult: scalars of :data:`SCENARIO_OUTPUTS` (NaN where the step
    did not run), plus ω_c and the equilibrium residual; the rest is ``res.to_json()``."""
    o, d = res.optimization, res.delay
    nan = math.nan
    verdict = verdict_of(res)
    scal = {"power_W": o.power if o is not None and o.success else nan,
            "muscle_force_N": o.muscle_force_sum if o is not None and o.success else nan,
            "max_re_lambda": o.max_real_eigenvalue if o is not None and o.success else nan,
            "equilibrium_residual": o.equilibrium_residual if o is not None and o.success else nan,
            "tau_m_s": d.tau_m if d is not None else nan,
            "omega_c_rad_s": d.omega_c if d is not None else nan,
            "stable": 1.0 if verdict == "stable" else 0.0}
    js = res.to_json()
    js.pop("timings_s", None)  # wall-clock: kept in elapsed_s, not in the deterministic JSON
    return {"status": res.status, "verdict": verdict,
            "scalars": {k: float(v) for k, v in scal.items()}, "result": js,
            "elapsed_s": elapsed}


def evaluate_scenario(definition: dict) -> dict:
    """Worker function: run the scenario of ``definition`` (``Scenario.to_dict()`` form) and
    return its store row. Never raises for solver trouble (run_scenario reports it); an
    unexpected exception becomes an error row with its traceback."""
    t0 = time.perf_counter()
    try:
        res = run_scenario(Scenario.from_dict({**definition,
                                               "readings": _readings(definition["readings"])}))
    except Exception as exc:  # noqa: BLE001 - a bug in one point must not stop the sweep
        import traceback
        return {"status": f"error: {type(exc).__name__}: {exc}", "verdict": "error", "scalars": {},
                "result": {"traceback": traceback.format_exc()},
                "elapsed_s": time.perf_counter() - t0}
    row = scenario_row(res, time.perf_counter() - t0)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _readings(d):
    return Readings.from_dict(d) if isinstance(d, dict) else d


SCENARIO = Evaluator("spine_ref.sweep.evaluate_scenario", evaluate_scenario, canonical_scenario)


# ------------------------------------------------------------------------------------ running
class Progress:
    """Counts, rate and ETA on stderr (at most every ``every`` s, and at the end)."""

    def __init__(self, total: int, reused: int, out=None, every: float = 2.0):
        self.total, self.reused, self.done, self.errors = total, reused, 0, 0
        self.t0 = time.perf_counter()
        self._last = 0.0
        self.out = out if out is not None else (lambda m: print(m, file=sys.stderr, flush=True))
        self.every = every

    def update(self, row, force=False):
        if row is not None:
            self.done += 1
            self.errors += str(row.get("verdict")) == "error"
        now = time.perf_counter()
        if not force and now - self._last < self.every and self.done < self.todo:
            return
        self._last = now
        el = now - self.t0
        rate = self.done / el if el > 0 else 0.0
        left = self.todo - self.done
        eta = left / rate if rate > 0 else math.inf
        self.out(f"sweep: {self.reused + self.done}/{self.total} points ({self.reused} from the "
                 f"store, {self.done}/{self.todo} computed, {self.errors} errors), "
                 f"{rate * 60:.1f}/min, ETA {_hms(eta)}")

    @property
    def todo(self):
        return self.total - self.reused


def _hms(s):
    if not math.isfinite(s):
        return "--:--"
    s = int(round(s))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"


@dataclass
class SweepRun:
    """Outcome of :func:`run_sweep`: design X (n_points, k), keys per point, rows by key,
    counts of points computed now and taken from the store, wall time, completeness."""

    spec: SweepSpec
    X: np.ndarray
    keys: list
    rows: dict
    computed: int
    reused: int
    wall_s: float
    complete: bool
    version: str = ""
    analysis: dict = field(default_factory=dict)

    def Y(self, output: str) -> np.ndarray:
        """Output ``output`` per design point (NaN where missing). Derived outputs:
        ``inv_tau_m_1_s`` = 1/τm (1/s; 0 for delay-independent stability, τm = ∞), finite
        wherever the delay margin was computed, so Morris can use every such point."""
        if output in DERIVED:
            src, f = DERIVED[output]
            with np.errstate(divide="ignore"):
                return f(self.Y(src))
        return np.array([_num(self.rows.get(k, {}).get(output)) for k in self.keys], dtype=float)


#: outputs computed from stored scalars at analysis time: name → (stored scalar, function)
DERIVED = {"inv_tau_m_1_s": ("tau_m_s", lambda t: 1.0 / t)}


def _num(v):
    return math.nan if v is None else float(v)


def run_sweep(spec, store, executor=None, *, evaluator: Evaluator = SCENARIO, progress=None,
              should_stop=None, version: str | None = None) -> SweepRun:
    """Run the sweep ``spec`` (path, dict or SweepSpec) into ``store`` (path or ResultStore) on
    ``executor`` (default: a local Dask cluster of the machine's cores, closed at the end).
    Points already stored (same definition, evaluator and code version) are not computed again.
    ``should_stop()`` true stops early (in-flight points are finished and stored)."""
    spec = load_spec(spec)
    store = open_store(store)
    version = version or code_version()
    X = design_matrix(spec)
    defs, keys = {}, []
    for i, u in enumerate(X):
        try:
            dfn = evaluator.canon(point_definition(spec, u))
        except SpineRefInputError as exc:
            raise SpineRefInputError(f"design point {i}: {exc}", file=spec.source) from None
        k = point_key(dfn, evaluator.name, version)
        keys.append(k)
        defs.setdefault(k, dfn)
    stored = store.known(defs)
    todo = [k for k in defs if k not in stored]
    prog = Progress(len(defs), len(defs) - len(todo), out=progress)
    prog.update(None, force=True)
    host = socket.gethostname()

    def on_result(k, row):
        full = {"key": k, "code_version": version, "evaluator": evaluator.name,
                "sweep": spec.name, "definition_json": canonical_json(defs[k]),
                "status": row.get("status"), "verdict": row.get("verdict"),
                "result_json": json.dumps(row.get("result"), sort_keys=True, default=str),
                "elapsed_s": row.get("elapsed_s"), "worker": row.get("worker", host),
                "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "scalars": row.get("scalars", {})}
        store.put(full)
        prog.update(row)

    own = executor is None
    if own:
        executor = DaskExecutor()
    t0 = time.perf_counter()
    try:
        complete = executor.run(evaluator.fn, ((k, defs[k]) for k in todo), on_result, should_stop)
    finally:
        if own:
            executor.close()
    wall = time.perf_counter() - t0
    prog.update(None, force=True)
    rows = store.get(defs)
    return SweepRun(spec=spec, X=X, keys=keys, rows=rows, computed=prog.done,
                    reused=prog.reused, wall_s=wall, complete=complete and len(rows) == len(defs),
                    version=version)

