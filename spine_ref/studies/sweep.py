"""Sweeps and global sensitivity (issue 10): a design over Scenario fields and readings, run in
parallel through an :mod:`executor <spine_ref.studies.executor>` into a resumable
:mod:`store <spine_ref.studies.sweepstore>`, with SALib's indices as the result.

A sweep spec (TOML, ``spine-ref sweep SPEC.toml``; or a dict for :func:`load_spec`; the whole
format, every key and output, is docs/sweeps.md)::

    name = "thesis_morris"
    outputs = ["power_W", "muscle_force_N", "tau_m_s", "max_re_lambda", "stable"]  # optional

    [base]                       # Scenario fields (spine_main.Scenario); default: the thesis scenario
    simulate = false
    [base.readings]              # reading fields (spine_ref.model.readings), or readings = "spec"
    load_kind = "dead"

    [design]                     # required: method; n (every method but grid); levels (grid)
    method = "morris"            # grid | random | lhs | morris | sobol
    n = 20                       # morris trajectories; sobol base samples (a power of 2);
                                 # random/lhs samples
    levels = 4                   # morris grid levels (default 4); grid: points per range factor
    seed = 0                     # default 0 (the design line on stderr marks defaults used)
    calc_second_order = false    # sobol only: also the second-order indices S2 (default false)

    [factors]                    # Scenario field or nested reading field "readings.<field>"
    q = [5.0, 40.0]                                   # a range (uniform)
    "readings.load_height_m" = [0.15, 0.30]
    n_starts = { bounds = [1, 5], type = "int" }      # rounded to an integer
    "readings.load_kind" = { levels = ["dead", "follower"] }   # categorical

Categorical factors enter SALib as the continuous index u ∈ [0, L) (level ⌊u⌋, L − 1 at the top
end), so Morris and Sobol treat them like any factor. In a Sobol (Saltelli) design u is uniform
on [0, L), so such a factor is a discrete uniform variable, each level with probability 1/L, and
its S1 and ST are the shares of the output's variance due to the choice of level (the variance
decomposition holds for any independent inputs, discrete ones included). An ``int`` factor is
rounded: its end values have half the probability of the inner ones.

A Sobol design is SALib's Saltelli sampling of a scrambled Sobol' sequence (``seed``): n base
samples (a power of 2, the sequence's balance; SALib warns otherwise) of two matrices A and B, and
per base sample the rows A, AB_1 … AB_k (A with factor i from B), with ``calc_second_order`` also
BA_1 … BA_k, then B: n·(k + 2) points, n·(2k + 2) with second order. Its analysis
(:func:`spine_ref.studies.sweep_analysis.analyse`) is SALib's ``sobol.analyze`` (S1, ST, S2 with
bootstrap confidence intervals) where the output is finite at every point; where it is not (no
equilibrium, no optimum), :func:`spine_ref.studies.sweep_analysis.sobol_partial` applies the same
estimators per factor to the base samples whose A, B and AB_i are all finite and says how many —
indices of the output where it is defined, a screening rather than a variance decomposition of
the whole design.

``evaluate = "q_critical"`` (top level; default ``"scenario"``) makes each point the direct
critical-stiffness search of its scenario instead of one run (:func:`spine_ref.studies.studies.q_critical`:
phase one per probe of q, a certificate where no q ≤ q_hi is stable; issue 20), with outputs
:data:`QCRIT_OUTPUTS` and an optional ``[q_critical]`` table ``q_lo``, ``q_hi``, ``step``
(default 0, 40, 0.1); q itself is then not a factor.

Each design point becomes one definition (the base with the factor values; for scenarios the
canonical ``Scenario.to_dict()``), keyed by :func:`spine_ref.studies.sweepstore.point_key` (definition,
evaluator, code version). Points already in the store are not computed again; the others run on
the executor and each finished row is stored at once (an interrupted sweep resumes). The results
per output (power W, summed muscle force N, τm s, max Re λ 1/s of the optimum, stable = 1 when the
verdict is "stable") go to SALib: Morris μ*, μ*-confidence and σ; Sobol S1 and ST with confidence
intervals; RBD-FAST S1 for random/LHS designs; a grid gives the table only.

This module defines, designs and runs a sweep; the indices and the outputs folder are
:mod:`spine_ref.studies.sweep_analysis` (re-exported here).
"""
from __future__ import annotations

import itertools
import json
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, field, fields, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np
import scipy.stats

from ..base.errors import SpineRefInputError
from ..base.file_limits import check_file_size
from .executor import DaskExecutor
from ..analysis.phase_one import phase_one
from ..model.readings import Readings, get_readings
from ..physics.joint_loads import LEVELS, joint_output_name
from ..pipeline.spine_main import Scenario, run_scenario
from .studies import q_critical
# what the results say (SALib indices, the outputs folder): spine_ref.studies.sweep_analysis, re-exported
from .sweep_analysis import (analyse, indices_table, level_fractions,  # noqa: F401
                             morris_partial, plot_fractions, plot_indices, write_outputs)
from .sweepstore import canonical_json, code_version, open_store, point_key

METHODS = ("grid", "random", "lhs", "morris", "sobol")
#: The largest design a sweep may ask for, in scenarios (design points): refused above it, before
#: the design is built (issue 19: a spec asking for 10⁹ scenarios would build a design matrix of
#: 8·10⁹·k bytes). At ≥ 1 s per scenario, 10⁶ are ≥ 6 days on 2 cores — past any study here (the
#: largest committed sweep, a 1000-trajectory Morris over 6 factors, is 7000 points); the design
#: is then ≤ 8·k MB.
MAX_POINTS = 1_000_000
#: the largest sweep spec file, bytes: a spec is a few hundred bytes (docs/sensitivity.md's are
#: < 1 KB); 1 MiB parses in milliseconds
MAX_SPEC_BYTES = 1 << 20
#: scalar results of a scenario row (units: W, N, s, 1/s, 1, —, N·m)
SCENARIO_OUTPUTS = ("power_W", "muscle_force_N", "tau_m_s", "max_re_lambda", "stable")
#: further scalars of every scenario row, defined also where there is no stable optimum (issue 20;
#: :func:`stability_scalars`): ``equilibrium_feasible`` 1 when some α ∈ [0, 1]^n holds the
#: equilibrium (the LP pre-check), else 0; ``stable_equilibrium`` 1 when a stable one exists (a
#: feasible optimum, or phase one's stable point), 0 when phase one found none or there is no
#: equilibrium; ``p1_min_abscissa_1_s`` the smallest spectral abscissa phase one reached when it
#: found no stable point (its certificate, :meth:`spine_ref.analysis.phase_one.PhaseOneResult.certificate`;
#: NaN otherwise); ``stability_deficit_1_s`` 0 where a stable equilibrium exists, that certificate
#: where none was found, NaN where there is no equilibrium. (A row's ``cpu_s``, beside
#: ``elapsed_s``, is the scenario's CPU time on its worker thread, s: a timing, not a result.)
STABILITY_OUTPUTS = ("equilibrium_feasible", "stable_equilibrium", "p1_min_abscissa_1_s",
                     "stability_deficit_1_s")
#: the intervertebral loads at the optimum (docs/model.md §13; NaN without an optimum), per level
#: and component, e.g. ``L4_L5_compression_N``, ``L5_S1_shear_ap_N`` (N)
LOAD_OUTPUTS = tuple(joint_output_name(lvl, c) for lvl in LEVELS
                     for c in ("compression_N", "shear_ap_N", "shear_lat_N"))
#: the default grid (q_lo, q_hi, step) of an ``evaluate = "q_critical"`` sweep: that of
#: :func:`spine_ref.studies.studies.q_critical`
Q_SEARCH_DEFAULT = (0.0, 40.0, 0.1)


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
    #: what each point computes (:data:`EVALUATE`): "scenario" (run_scenario) or "q_critical"
    #: (the direct critical-stiffness search of :func:`spine_ref.studies.studies.q_critical`, issue 20)
    evaluate: str = "scenario"
    #: the q_critical search's grid (q_lo, q_hi, step), part of each point's key
    q_search: tuple = Q_SEARCH_DEFAULT
    #: design keys the spec did not give (their defaults were used; said by :meth:`describe`)
    defaulted: tuple[str, ...] = ()
    #: Sobol only: also the second-order indices (SALib's BA_i rows: n·(2k + 2) points)
    calc_second_order: bool = False

    def describe(self, n_points: int) -> str:
        """One line: the method, its size keys (defaults marked) and the number of points."""
        parts = [self.method] + ([] if self.method == "grid" else [f"n = {self.n}"])
        if self.method in ("grid", "morris"):
            parts.append(f"levels = {self.levels}" + (" (default)" if "levels" in self.defaulted
                                                       else ""))
        if self.method != "grid":
            parts.append(f"seed = {self.seed}" + (" (default)" if "seed" in self.defaulted
                                                   else ""))
        if self.method == "sobol":
            parts.append(f"calc_second_order = {str(self.calc_second_order).lower()}"
                         + (" (default)" if "calc_second_order" in self.defaulted else ""))
        k = len(self.factors)
        return (f"design of {self.source}: {', '.join(parts)}; {k} factor{'s' * (k != 1)} → "
                f"{n_points} design points")

    @property
    def n_points(self) -> int:
        """The number of design points (scenarios) the design asks for, computed without building
        it: grid Π levels; Morris n·(k + 1); Sobol n·(k + 2) (first and total order), n·(2k + 2)
        with second order; random and LHS n."""
        k = len(self.factors)
        if self.method == "grid":
            return math.prod(len(f.levels) if f.levels else self.levels for f in self.factors)
        if self.method == "morris":
            return self.n * (k + 1)
        if self.method == "sobol":
            return self.n * (2 * k + 2 if self.calc_second_order else k + 2)
        return self.n

    def check_size(self) -> None:
        """Refuse a design of more than :data:`MAX_POINTS` scenarios, naming the spec."""
        n = self.n_points
        if n > MAX_POINTS:
            raise SpineRefInputError(
                f"the {self.method} design asks for {n:,} scenarios, over the limit of "
                f"{MAX_POINTS:,} (lower design.n or design.levels, or use fewer factors)",
                file=self.source, parameter="design")

    @property
    def problem(self) -> dict:
        """The SALib problem dict."""
        return {"num_vars": len(self.factors), "names": [f.name for f in self.factors],
                "bounds": [f.salib_bounds for f in self.factors]}


def example_specs() -> list[Path]:
    """The shipped sweep examples: ``tools/sweeps/*.toml`` of the checkout, installed by the wheel
    as ``spine_ref/sweeps/`` (setup.py)."""
    here = Path(__file__).resolve().parent.parent          # spine_ref/
    for d in (here / "sweeps", here.parent / "tools" / "sweeps"):
        if d.is_dir():
            return sorted(d.glob("*.toml"))
    return []


def example_spec(path) -> Path | None:
    """The shipped example a missing spec path names (``thesis_morris``, ``thesis_morris.toml``
    or ``tools/sweeps/thesis_morris.toml`` typed from the README in another folder), or None."""
    name = Path(path).name
    name = name if name.endswith(".toml") else f"{name}.toml"
    return next((p for p in example_specs() if p.name == name), None)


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
            check_file_size(path, MAX_SPEC_BYTES, "sweep spec")   # before it is read
            d = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            example = example_spec(path)
            if example is None:
                raise SpineRefInputError(
                    "no such sweep spec (the shipped examples, usable by name: "
                    f"{', '.join(sorted(p.stem for p in example_specs()))})",
                    file=str(path)) from None
            return load_spec(example)
        except tomllib.TOMLDecodeError as exc:
            raise SpineRefInputError(f"not valid TOML: {exc}", file=str(path)) from None
        source = str(path)
        d.setdefault("name", path.stem)
    else:
        d = dict(spec)
    src = source or "<dict>"

    def bad(msg, key):
        return SpineRefInputError(msg, file=src, parameter=key)

    known = {"name", "base", "design", "factors", "outputs", "evaluate", "q_critical"}
    if set(d) - known:
        raise bad(f"unknown keys {sorted(set(d) - known)}; known: {sorted(known)}", "spec")
    design = d.get("design")
    if not isinstance(design, dict) or not design:
        raise bad("missing: a sweep needs a [design] table with method = "
                  f"{' | '.join(repr(m) for m in METHODS)} (and n = the sample size)", "design")
    design = dict(design)
    if "method" not in design:
        raise bad(f"missing: method = one of {', '.join(repr(m) for m in METHODS)}",
                  "design.method")
    method = design.pop("method")
    if method not in METHODS:
        raise bad(f"must be one of {METHODS}, got {method!r}", "design.method")
    raw = d.get("factors", {})
    if not raw:
        raise bad("a sweep needs at least one factor", "factors")
    # the keys that set the design's size are never silently defaulted: n for every method but
    # grid (it has none), levels for a grid with a range factor (its points per range)
    if method != "grid" and "n" not in design:
        raise bad(f"missing: n = {N_MEANING[method]} (no default: it sets the design's size)",
                  "design.n")
    if method == "grid" and "levels" not in design and any(
            not (isinstance(fv, dict) and "levels" in fv) for fv in raw.values()):
        raise bad("missing: levels = points per range factor of the grid (no default: it sets "
                  "the design's size)", "design.levels")
    defaulted = tuple(k for k in ("levels", "seed", "calc_second_order") if k not in design
                      and not (k == "levels" and method not in ("grid", "morris"))
                      and not (k == "calc_second_order" and method != "sobol"))
    n, levels, seed = design.pop("n", 0), design.pop("levels", 4), design.pop("seed", 0)
    second = design.pop("calc_second_order", False)
    if design:
        raise bad(f"unknown keys {sorted(design)} (n, levels, seed, method, calc_second_order)",
                  "design")
    if not isinstance(second, bool):
        raise bad(f"must be true or false, got {second!r}", "design.calc_second_order")
    if second and method != "sobol":
        raise bad(f"second-order indices are a Sobol design's (method = \"sobol\"), not "
                  f"{method!r}'s", "design.calc_second_order")
    for k, v in (("n", n), ("levels", levels), ("seed", seed)):
        if k == "n" and method == "grid" and v == 0:
            continue
        if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "seed" else 1):
            raise bad(f"must be a positive integer, got {v!r}", f"design.{k}")
    if method == "sobol" and n & (n - 1):
        # the Sobol' sequence is balanced (each dyadic box equally filled) only over 2^m points;
        # SALib warns otherwise. Refused rather than warned: the nearest powers are named
        lo = 1 << (n.bit_length() - 1)
        raise bad(f"must be a power of 2 for a Sobol design (the Sobol' sequence's balance), got "
                  f"{n} (e.g. {lo} or {2 * lo})", "design.n")
    factors = []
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
    evaluate = d.get("evaluate", "scenario")
    if evaluate not in EVALUATE:
        raise bad(f"must be one of {tuple(EVALUATE)}, got {evaluate!r}", "evaluate")
    q_search = Q_SEARCH_DEFAULT
    if "q_critical" in d:
        qs = d["q_critical"]
        if evaluate != "q_critical" or not isinstance(qs, dict) or set(qs) - {"q_lo", "q_hi",
                                                                              "step"}:
            raise bad("a [q_critical] table (q_lo, q_hi, step) goes with evaluate = "
                      f"\"q_critical\", got {qs!r}", "q_critical")
        q_search = tuple(qs.get(k, dflt) for k, dflt in zip(("q_lo", "q_hi", "step"), q_search))
        if not (all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in q_search) and 0 <= q_search[0] < q_search[1]
                and 0 < q_search[2] <= q_search[1] - q_search[0]):
            raise bad(f"needs 0 ≤ q_lo < q_hi and 0 < step ≤ q_hi − q_lo, got {q_search}",
                      "q_critical")
        q_search = tuple(float(v) for v in q_search)
    if evaluate == "q_critical":
        if any(f.name == "q" for f in factors) or "q" in d.get("base", {}):
            raise bad("q is what a q_critical sweep searches for: it cannot be a factor or a "
                      "base value (set the search's range in [q_critical])", "factors.q")
        if "outputs" not in d:
            d = {**d, "outputs": list(QCRIT_OUTPUTS)}
    outputs = tuple(d.get("outputs", SCENARIO_OUTPUTS))
    sp = SweepSpec(name=str(d.get("name", "sweep")), base=dict(d.get("base", {})),
                   factors=tuple(factors), method=method, n=n, levels=levels, seed=seed,
                   outputs=outputs, source=src, defaulted=defaulted, evaluate=evaluate,
                   q_search=q_search, calc_second_order=second)
    sp.check_size()
    return sp


#: what ``n`` of a design is, per method (messages and :meth:`SweepSpec.describe`)
N_MEANING = {"random": "the number of random samples", "lhs": "the number of Latin-hypercube "
             "samples", "morris": "the number of Morris trajectories (each k + 1 points)",
             "sobol": "the number of Sobol base samples, a power of 2 (each k + 2 points, "
                      "2k + 2 with calc_second_order)"}


# ------------------------------------------------------------------------------------ design
def design_matrix(spec: SweepSpec) -> np.ndarray:
    """The design points (n_points, n_factors) in SALib's coordinates (bounds; level index for
    categorical factors): grid, uniform random, Latin hypercube (SALib), Morris trajectories
    (SALib, ``levels`` grid levels), Sobol/Saltelli (SALib; second order with
    ``calc_second_order``)."""
    spec.check_size()     # before anything of the size of the design is allocated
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
    return sobol.sample(pr, spec.n, calc_second_order=spec.calc_second_order, seed=spec.seed)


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


def stability_gate(res) -> dict | None:
    """The phase-one answer for a ScenarioResult, as a certificate dict
    (:meth:`spine_ref.analysis.phase_one.PhaseOneResult.certificate`): the one the optimiser recorded
    (``precheck["phase_one"]``, when phase one found no stable point), else — when there is no
    optimum although the equilibrium is feasible (the power starts failed where phase one may have
    found a stable point) — phase one run again on the scenario's problem (deterministic: same
    problem, margin, starts and seed as run_scenario's). None when a feasible optimum exists (it is
    itself a stable equilibrium), the equilibrium is infeasible, or there is no problem."""
    o = res.optimization
    if o is None or o.success:
        return None
    pre = o.precheck if isinstance(o.precheck, dict) else {}
    if isinstance(pre.get("phase_one"), dict):
        return pre["phase_one"]
    if pre.get("feasible") is False or res.problem is None:
        return None
    sc = res.scenario
    return phase_one(res.problem, sc.margin, n_starts=sc.n_starts, seed=sc.seed).certificate()


def stability_scalars(res, gate: dict | None) -> dict:
    """The :data:`STABILITY_OUTPUTS` of a result and its :func:`stability_gate`."""
    o, nan = res.optimization, math.nan
    pre = o.precheck if o is not None and isinstance(o.precheck, dict) else {}
    eq = (nan if o is None else 0.0 if pre.get("feasible") is False
          or o.status == "infeasible equilibrium" else 1.0)
    if o is not None and o.success:
        st = 1.0
    elif gate is not None and gate.get("stable") is not None:
        st = 1.0 if gate["stable"] else 0.0
    else:
        st = 0.0 if eq == 0.0 else nan
    p1 = float(gate["min_abscissa"]) if gate is not None and gate.get("stable") is False else nan
    deficit = 0.0 if st == 1.0 else (p1 if st == 0.0 and eq == 1.0 else nan)
    return {"equilibrium_feasible": eq, "stable_equilibrium": st, "p1_min_abscissa_1_s": p1,
            "stability_deficit_1_s": deficit}


def load_scalars(res) -> dict:
    """The :data:`LOAD_OUTPUTS` of a result (NaN where there is no optimum)."""
    jl = getattr(res, "joint_loads", None)
    out = {}
    for d, lvl in enumerate(LEVELS):
        for c, arr in (("compression_N", "compression"), ("shear_ap_N", "shear_ap"),
                       ("shear_lat_N", "shear_lat")):
            out[joint_output_name(lvl, c)] = (math.nan if jl is None
                                              else float(getattr(jl, arr)[d]))
    return out


def scenario_row(res, elapsed: float | None = None, cpu: float | None = None) -> dict:
    """The store row of a ScenarioResult: scalars of :data:`SCENARIO_OUTPUTS` and
    :data:`STABILITY_OUTPUTS` (NaN where the step did not run), plus ω_c, the equilibrium residual
    (timings: ``elapsed_s`` wall, ``cpu_s`` CPU time of the worker thread); the rest is
    ``res.to_json()``, with the phase-one certificate when there is one."""
    o, d = res.optimization, res.delay
    nan = math.nan
    verdict = verdict_of(res)
    cert = stability_gate(res)
    scal = {"power_W": o.power if o is not None and o.success else nan,
            "muscle_force_N": o.muscle_force_sum if o is not None and o.success else nan,
            "max_re_lambda": o.max_real_eigenvalue if o is not None and o.success else nan,
            "equilibrium_residual": o.equilibrium_residual if o is not None and o.success else nan,
            "tau_m_s": d.tau_m if d is not None else nan,
            "omega_c_rad_s": d.omega_c if d is not None else nan,
            "stable": 1.0 if verdict == "stable" else 0.0,
            **stability_scalars(res, cert), **load_scalars(res)}
    js = res.to_json()
    js.pop("timings_s", None)  # wall-clock: kept in elapsed_s, not in the deterministic JSON
    if cert is not None:
        js["phase_one"] = {k: v for k, v in cert.items() if k != "time_s"}
    return {"status": res.status, "verdict": verdict,
            "scalars": {k: float(v) for k, v in scal.items()}, "result": js,
            "elapsed_s": elapsed, "cpu_s": cpu}


def evaluate_scenario(definition: dict) -> dict:
    """Worker function: run the scenario of ``definition`` (``Scenario.to_dict()`` form) and
    return its store row. Never raises for solver trouble (run_scenario reports it); an
    unexpected exception becomes an error row with its traceback."""
    t0, c0 = time.perf_counter(), time.thread_time()
    try:
        res = run_scenario(Scenario.from_dict({**definition,
                                               "readings": _readings(definition["readings"])}))
    except Exception as exc:  # noqa: BLE001 - a bug in one point must not stop the sweep
        return _error_row(exc, t0, c0)
    row = scenario_row(res, time.perf_counter() - t0, time.thread_time() - c0)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _readings(d):
    return Readings.from_dict(d) if isinstance(d, dict) else d


def _error_row(exc, t0, c0) -> dict:
    """The store row of a point whose evaluation raised: the error and its traceback."""
    import traceback
    return {"status": f"error: {type(exc).__name__}: {exc}", "verdict": "error", "scalars": {},
            "result": {"traceback": traceback.format_exc()},
            "elapsed_s": time.perf_counter() - t0, "cpu_s": time.thread_time() - c0}


#: the evaluator names are stored identifiers (part of every point's key, sweepstore.point_key), not
#: import paths: they kept the flat name when the module moved to spine_ref/studies/ (issue 27)
SCENARIO = Evaluator("spine_ref.sweep.evaluate_scenario", evaluate_scenario, canonical_scenario)

#: scalars of a q_critical point: ``q_critical`` the smallest q of the search grid with a stable
#: equilibrium (NaN when there is none up to q_hi), ``q_critical_found`` 1/0, and
#: ``p1_min_abscissa_at_q_hi_1_s`` phase one's certificate at q_hi when none was found (NaN
#: otherwise); ``n_probes`` the number of q probed
QCRIT_OUTPUTS = ("q_critical", "q_critical_found", "p1_min_abscissa_at_q_hi_1_s", "n_probes")


def evaluate_q_critical(definition: dict) -> dict:
    """Worker function of ``evaluate = "q_critical"``: the direct critical-stiffness search
    (:func:`spine_ref.studies.studies.q_critical`, phase one per probe) of the scenario of
    ``definition`` ({"scenario": Scenario.to_dict() form, "search": [q_lo, q_hi, step]}), as a
    store row. Never raises for solver trouble; an unexpected exception is an error row."""
    t0, c0 = time.perf_counter(), time.thread_time()
    try:
        d = definition["scenario"]
        sc = Scenario.from_dict({**d, "readings": _readings(d["readings"])})
        q_lo, q_hi, step = definition["search"]
        r = q_critical(sc, q_lo=q_lo, q_hi=q_hi, step=step)
    except Exception as exc:  # noqa: BLE001 - a bug in one point must not stop the sweep
        return _error_row(exc, t0, c0)
    found = r["q_critical"] is not None
    # the grid's top probe (q_hi itself only when q_hi − q_lo is a multiple of the step); with
    # no stable q it is the only probe run
    top = max(r["runs"])
    cert = r["certificates"].get(top) if not found else None
    scal = {"q_critical": float(r["q_critical"]) if found else math.nan,
            "q_critical_found": 1.0 if found else 0.0,
            "p1_min_abscissa_at_q_hi_1_s": float(cert["min_abscissa"]) if cert else math.nan,
            "n_probes": float(len(r["runs"]))}
    result = {"q_critical": r["q_critical"], "message": r["message"], "method": r["method"],
              "runs": {str(k): bool(v) for k, v in sorted(r["runs"].items())}}
    return {"status": "ok", "verdict": "q_critical found" if found else
            f"no stable equilibrium up to q = {top:g}", "scalars": scal, "result": result,
            "elapsed_s": time.perf_counter() - t0, "cpu_s": time.thread_time() - c0,
            "worker": f"{socket.gethostname()}:{os.getpid()}"}


def q_critical_evaluator(search) -> Evaluator:
    """The evaluator of ``evaluate = "q_critical"`` for a search grid (q_lo, q_hi, step): the
    grid is part of each point's canonical definition, hence of its key."""
    grid = [float(v) for v in search]
    return Evaluator("spine_ref.sweep.evaluate_q_critical", evaluate_q_critical,
                     lambda d: {"scenario": canonical_scenario(d), "search": grid})


#: the spec's ``evaluate`` values
EVALUATE = ("scenario", "q_critical")


#: the timings every stored row carries beside its scalars (s; usable as outputs)
TIMING_OUTPUTS = ("elapsed_s", "cpu_s")


def known_outputs(evaluate: str) -> tuple[str, ...]:
    """The output names a spec with this ``evaluate`` may ask for: what the built-in evaluator's
    rows carry (docs/sweeps.md, "Outputs"), the derived ones and the timings."""
    if evaluate == "q_critical":
        return QCRIT_OUTPUTS + TIMING_OUTPUTS
    return (SCENARIO_OUTPUTS + ("equilibrium_residual", "omega_c_rad_s") + STABILITY_OUTPUTS
            + LOAD_OUTPUTS + tuple(DERIVED) + TIMING_OUTPUTS)


def check_outputs(spec: SweepSpec) -> None:
    """Refuse outputs the spec's built-in evaluator does not produce (issue 29: an unknown name
    was accepted and gave a NaN column with no indices after the whole sweep had run)."""
    known = known_outputs(spec.evaluate)
    unknown = [o for o in spec.outputs if o not in known]
    if unknown:
        raise SpineRefInputError(
            f"unknown outputs {unknown} for evaluate = {spec.evaluate!r}; known: "
            f"{', '.join(known)} (docs/sweeps.md)", file=spec.source, parameter="outputs")


def evaluator_of(spec: SweepSpec) -> Evaluator:
    """The evaluator a spec asks for (``evaluate``)."""
    return SCENARIO if spec.evaluate == "scenario" else q_critical_evaluator(spec.q_search)


# ------------------------------------------------------------------------------------ running
#: the machine's 1-min load average is sampled at most this often while a sweep runs (s): the
#: average itself moves on a minute's scale, so finer samples would repeat each other
LOAD_EVERY_S = 15.0


class Progress:
    """Counts, rate and ETA on stderr (at most every ``every`` s, and at the end), and the
    machine's 1-min load average sampled on the way (:attr:`load`: what the run's wall and CPU
    times were measured under; at the first and the last report, and at most every
    :data:`LOAD_EVERY_S` between). ``on_sample(samples)``, if given, is called after each sample
    with the samples so far (e.g. to checkpoint a long run)."""

    def __init__(self, total: int, reused: int, out=None, every: float = 2.0, on_sample=None):
        self.total, self.reused, self.done, self.errors = total, reused, 0, 0
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._last_load = -math.inf
        self.load_samples: list[float] = []
        self.out = out if out is not None else (lambda m: print(m, file=sys.stderr, flush=True))
        self.every = every
        self.on_sample = on_sample

    def _sample_load(self, now, force):
        if (force or now - self._last_load >= LOAD_EVERY_S) and hasattr(os, "getloadavg"):
            self._last_load = now
            self.load_samples.append(float(os.getloadavg()[0]))
            if self.on_sample is not None:
                self.on_sample(list(self.load_samples))

    @property
    def load(self) -> dict:
        """The load samples' summary: mean, min, max, how many, and the machine's cores."""
        v = self.load_samples
        if not v:
            return {}
        return {"mean": sum(v) / len(v), "min": min(v), "max": max(v), "samples": len(v),
                "cores": os.cpu_count()}

    def update(self, row, force=False):
        if row is not None:
            self.done += 1
            self.errors += str(row.get("verdict")) == "error"
        now = time.perf_counter()
        if not force and now - self._last < self.every and self.done < self.todo:
            return
        self._last = now
        self._sample_load(now, force)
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
    #: the 1-min load average during the run (Progress.load; empty for a run not computed here)
    load: dict = field(default_factory=dict)
    #: a first-order Sobol design's ST on its nested prefixes (sweep_analysis.sobol_convergence;
    #: filled by write_outputs, so a caller after it need not compute it again)
    convergence: dict = field(default_factory=dict)

    def Y(self, output: str) -> np.ndarray:
        """Output ``output`` per design point (NaN where missing). Derived outputs:
        ``inv_tau_m_1_s`` = 1/τm (1/s; 0 for delay-independent stability, τm = ∞), finite
        wherever the delay margin was computed, so Morris can use every such point;
        ``tau_m_percentile`` = τm's percentile among this design's points
        (:func:`design_percentile`)."""
        if output in DERIVED:
            src, f = DERIVED[output]
            with np.errstate(divide="ignore"):
                return f(self.Y(src))
        return np.array([_num(self.rows.get(k, {}).get(output)) for k in self.keys], dtype=float)


def design_percentile(y: np.ndarray) -> np.ndarray:
    """The percentile of each value among the design's values: (midrank − ½)/n over the n points
    where y is not NaN (ties, τm = ∞ among them, share their mean rank), NaN where y is. A
    monotone, bounded transform for an output whose variance a few extreme points make (the
    rank transformation of Saltelli & Sobol 1995, Reliab. Eng. Syst. Saf. 50:225); the indices
    of it are those of the output's rank, which depends on the analysed design as a whole."""
    y = np.asarray(y, dtype=float)
    out = np.full(y.shape, math.nan)
    ok = ~np.isnan(y)
    if ok.any():
        out[ok] = (scipy.stats.rankdata(y[ok], method="average") - 0.5) / int(ok.sum())
    return out


#: outputs computed from stored scalars at analysis time: name → (stored scalar, function of
#: that scalar over the design's points)
DERIVED = {"inv_tau_m_1_s": ("tau_m_s", lambda t: 1.0 / t),
           "tau_m_percentile": ("tau_m_s", design_percentile)}


def _num(v):
    return math.nan if v is None else float(v)


def _require_sobol(spec: SweepSpec) -> None:
    if spec.method != "sobol":
        raise SpineRefInputError(f"a prefix of base samples needs a Sobol design, not "
                                 f"{spec.method!r}", file=spec.source, parameter="design.method")


def sobol_prefix(spec, n: int) -> SweepSpec:
    """The first ``n`` base samples of the Sobol design ``spec``: the complete Sobol design of
    ``n`` (SALib's scrambled Sobol' sequence with the same seed is a sequence, so the smaller
    design is the larger one's first n·(k + 2) rows, n·(2k + 2) with second order; checked here,
    not assumed). Named ``<name>.n<n>``. ``n`` must be a power of 2 from 2 to ``design.n``."""
    spec = load_spec(spec)
    _require_sobol(spec)
    if not isinstance(n, int) or n < 2 or n & (n - 1) or n > spec.n:
        raise SpineRefInputError(f"the prefix must be a power of 2 from 2 to design.n = {spec.n}, "
                                 f"got {n!r}", file=spec.source, parameter="design.n")
    sub = replace(spec, n=n, name=f"{spec.name}.n{n}")
    Xs = design_matrix(sub)
    if not np.array_equal(Xs, design_matrix(spec)[:len(Xs)]):
        raise SpineRefInputError(f"the design of n = {n} is not the first {n} base samples of "
                                 f"n = {spec.n} (SALib's Saltelli sampling is not nested here)",
                                 file=spec.source, parameter="design.n")
    return sub


def _stored_matches(spec: SweepSpec, store, evaluator=None) -> tuple[np.ndarray, list]:
    """The design of ``spec`` and, per design point, its stored row or None. A point matches a
    row of the spec's evaluator whose definition agrees on every field the stored one has
    (fields added to Scenario since, at their default None, are ignored; one not at its default
    is refused), whatever the code version and whichever sweep stored it (a nested design's rows
    may carry the larger design's name; a definition stored by several sweeps takes this
    sweep's row)."""
    path = Path(store)
    if not path.is_file():           # (opening it would create an empty store)
        raise SpineRefInputError("no such results store — run the sweep first", file=path)
    ev = evaluator if evaluator is not None else evaluator_of(spec)
    rows = [r for r in open_store(path).rows() if r.get("evaluator") == ev.name]
    if not rows:
        raise SpineRefInputError(f"the results store holds no rows of the evaluator {ev.name} — "
                                 "run the sweep first", file=path)
    by_def = {}
    for r in sorted(rows, key=lambda r: r.get("sweep") == spec.name):
        by_def[canonical_json(json.loads(r["definition_json"]))] = r
    have = set(json.loads(rows[0]["definition_json"]))
    X = design_matrix(spec)
    out = []
    for i, u in enumerate(X):
        d = ev.canon(point_definition(spec, u))
        extra = {k: v for k, v in d.items() if k not in have}
        if any(v is not None for v in extra.values()):
            raise SpineRefInputError(f"design point {i}: the fields {sorted(extra)} are not in "
                                     "the stored definitions and not at their defaults",
                                     file=path)
        out.append(by_def.get(canonical_json({k: v for k, v in d.items() if k in have})))
    return X, out


def run_from_store(spec, store, *, evaluator: Evaluator | None = None,
                   prefix: int | str | None = None) -> SweepRun:
    """The SweepRun of ``spec`` from the rows already in ``store``, computing nothing (matched by
    definition: :func:`_stored_matches`); every design point must be stored, else a
    SpineRefInputError says how many are missing and, for a Sobol design, the largest complete
    prefix (:func:`complete_prefix`). ``prefix``: the run of :func:`sobol_prefix` (spec, prefix)
    instead, ``"largest"`` for the largest complete one (the store matched once). ``version``
    lists the stored rows' code versions; ``evaluator`` (default: the spec's) is the one whose
    rows count."""
    spec = load_spec(spec)
    if prefix == "largest":
        _require_sobol(spec)
        X, m = _stored_matches(spec, store, evaluator)
        n = _complete_prefix(spec, m)
        if n is None:
            raise SpineRefInputError(f"not even the first 2 base samples of {spec.name} are in "
                                     "the store", file=Path(store))
        spec = sobol_prefix(spec, n)       # nested: its points are the first ones of X
        X, m = X[:spec.n_points], m[:spec.n_points]
    else:
        if prefix is not None:
            spec = sobol_prefix(spec, prefix)
        X, m = _stored_matches(spec, store, evaluator)
    missing = [i for i, r in enumerate(m) if r is None]
    if missing:
        n = _complete_prefix(spec, m) if spec.method == "sobol" else None
        raise SpineRefInputError(
            f"{len(missing)} of the {len(m)} design points of {spec.name} are not in the store "
            f"(the first: point {missing[0]})" + (
                f"; its first {n} base samples are complete (--prefix {n})" if n else ""),
            file=Path(store))
    keys = [r["key"] for r in m]
    rows = {r["key"]: r for r in m}
    return SweepRun(spec=spec, X=X, keys=keys, rows=rows, computed=0, reused=len(rows),
                    wall_s=0.0, complete=True,
                    version=", ".join(sorted({r["code_version"] for r in rows.values()})))


def _complete_prefix(spec: SweepSpec, matches: list) -> int | None:
    per = len(matches) // spec.n
    n = spec.n
    while n >= 2:
        if all(r is not None for r in matches[:n * per]):
            return n
        n //= 2
    return None


def complete_prefix(spec, store, *, evaluator: Evaluator | None = None) -> int | None:
    """The largest power of 2 n ≤ design.n whose first n base samples of the Sobol design
    ``spec`` are all in ``store`` (None if not even 2 are)."""
    spec = load_spec(spec)
    _require_sobol(spec)
    return _complete_prefix(spec, _stored_matches(spec, store, evaluator)[1])


def run_sweep(spec, store, executor=None, *, evaluator: Evaluator | None = None, progress=None,
              should_stop=None, version: str | None = None, on_load_sample=None) -> SweepRun:
    """Run the sweep ``spec`` (path, dict or SweepSpec) into ``store`` (path or ResultStore) on
    ``executor`` (default: a local Dask cluster of the machine's cores, closed at the end).
    Points already stored (same definition, evaluator and code version) are not computed again.
    ``should_stop()`` true stops early (in-flight points are finished and stored). ``evaluator``
    (default: the spec's ``evaluate``, :func:`evaluator_of`) is what each point computes.
    ``on_load_sample(samples)`` is called at each of the run's load samples (:class:`Progress`)."""
    spec = load_spec(spec)
    if evaluator is None:
        check_outputs(spec)       # a misspelt output would be a NaN column after the whole run
        evaluator = evaluator_of(spec)
    version = version or code_version()
    X = design_matrix(spec)
    say = progress if progress is not None else (lambda m: print(m, file=sys.stderr, flush=True))
    say(spec.describe(len(X)))
    defs, keys = {}, []
    for i, u in enumerate(X):   # every point is checked before the store is created
        try:
            dfn = evaluator.canon(point_definition(spec, u))
        except SpineRefInputError as exc:
            raise SpineRefInputError(f"design point {i}: {exc}", file=spec.source) from None
        k = point_key(dfn, evaluator.name, version)
        keys.append(k)
        defs.setdefault(k, dfn)
    store = open_store(store)
    stored = store.known(defs)
    todo = [k for k in defs if k not in stored]
    prog = Progress(len(defs), len(defs) - len(todo), out=say, on_sample=on_load_sample)
    prog.update(None, force=True)
    host = socket.gethostname()

    def on_result(k, row):
        full = {"key": k, "code_version": version, "evaluator": evaluator.name,
                "sweep": spec.name, "definition_json": canonical_json(defs[k]),
                "status": row.get("status"), "verdict": row.get("verdict"),
                "result_json": json.dumps(row.get("result"), sort_keys=True, default=str),
                "elapsed_s": row.get("elapsed_s"), "cpu_s": row.get("cpu_s"),
                "worker": row.get("worker", host),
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
                    version=version, load=prog.load)

