"""What a sweep's results say (issue 8): SALib's sensitivity indices per output (Morris, Sobol,
RBD-FAST; :func:`analyse`, :func:`morris_partial`, :func:`sobol_partial`), their table and
figure, and the folder of a finished sweep (:func:`write_outputs`: results.csv, indices.csv/.md/
.png, indices_second_order.csv for a Sobol design with second order, sweep.json).

The other half of :mod:`spine_ref.studies.sweep` (which defines the spec, the design and runs it): this
module only reads a finished :class:`spine_ref.studies.sweep.SweepRun` (``spec``, ``X``, ``Y(name)``,
``rows``, ``keys``) and imports nothing of the sweep, which re-exports its names.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..base.files import atomic_write
from ..pipeline.plots import pyplot, save
from .sweepstore import atomic_write_csv, export_rows


def analyse(run, *, conf_level: float = 0.95, num_resamples: int = 1000) -> dict:
    """SALib indices per output of ``run`` (:class:`spine_ref.studies.sweep.SweepRun`): {output:
    {"method", "names", index arrays…, "n_used", "note"}}. Where an output is non-finite at some
    points: Morris uses the steps with both ends finite (:func:`morris_partial`); Sobol the base
    samples whose A, B and AB_i are finite, per factor (:func:`sobol_partial`; S1 and ST only);
    RBD-FAST needs every point finite (else the output is skipped with a note). Each says how
    many were used."""
    spec = run.spec
    pr, k = spec.problem, len(spec.factors)
    out = {}
    for name in spec.outputs:
        Y = run.Y(name)
        res = {"method": spec.method, "names": pr["names"], "note": ""}
        fin = np.isfinite(Y)
        if spec.method == "morris":
            from SALib.analyze import morris
            traj = fin.reshape(-1, k + 1).all(axis=1)
            if traj.all():
                res["n_used"] = int(traj.size)
                Si = morris.analyze(pr, run.X, Y, num_levels=spec.levels, conf_level=conf_level,
                                    num_resamples=num_resamples, seed=spec.seed)
                for key in ("mu", "mu_star", "sigma", "mu_star_conf"):
                    res[key] = np.asarray(Si[key], dtype=float)
            else:
                res.update(morris_partial(pr, run.X, Y, conf_level=conf_level,
                                          num_resamples=num_resamples, seed=spec.seed))
                res["note"] = (f"{(~traj).sum()} of {traj.size} trajectories have points with a "
                               f"non-finite {name}: effects from the finite steps only "
                               f"({res['n_used']} of {traj.size * k})")
        elif spec.method == "sobol":
            second = bool(getattr(spec, "calc_second_order", False))
            n_base = Y.size // (2 * k + 2 if second else k + 2)
            if not fin.any():
                res["n_used"], res["n_base"] = 0, [0] * k
                res["note"] = f"{name} is non-finite at every point: no indices"
                for key in ("S1", "S1_conf", "ST", "ST_conf"):
                    res[key] = np.full(k, np.nan)
            elif np.ptp(Y[fin]) == 0:
                res["n_base"] = base_counts(fin, k, second)
                res["n_used"] = int(sum(res["n_base"]))
                res["note"] = (f"{name} is constant over the design"
                               + ("" if fin.all() else " where it is finite")
                               + ": every index is 0")
                for key in ("S1", "S1_conf", "ST", "ST_conf"):
                    res[key] = np.zeros(k)
            elif fin.all():
                from SALib.analyze import sobol
                Si = sobol.analyze(pr, Y, calc_second_order=second, conf_level=conf_level,
                                   num_resamples=num_resamples, seed=spec.seed or None)
                for key in ("S1", "S1_conf", "ST", "ST_conf") + (("S2", "S2_conf") if second
                                                                 else ()):
                    res[key] = np.asarray(Si[key], dtype=float)
                res["n_base"] = [int(n_base)] * k
                res["n_used"] = int(sum(res["n_base"]))
            else:
                res.update(sobol_partial(pr, Y, calc_second_order=second, conf_level=conf_level,
                                         num_resamples=num_resamples, seed=spec.seed))
                nb = res["n_base"]
                res["note"] = (f"{(~fin).sum()} of {Y.size} points have a non-finite {name}: "
                               f"indices from the base samples with A, B and AB_i finite "
                               f"({min(nb)}–{max(nb)} of {n_base} per factor)"
                               + ("; no second order" if second else ""))
        elif spec.method in ("random", "lhs"):
            res["n_used"] = int(fin.sum())
            if not fin.all():
                res["note"] = f"{(~fin).sum()} points with a non-finite {name}: no indices"
                out[name] = res
                continue
            if np.ptp(Y) == 0:
                res["note"] = f"{name} is constant over the design: every index is 0"
                out[name] = res
                continue
            from SALib.analyze import rbd_fast
            Si = rbd_fast.analyze(pr, run.X, Y, conf_level=conf_level,
                                  num_resamples=num_resamples, seed=spec.seed)
            for key in ("S1", "S1_conf"):
                res[key] = np.asarray(Si[key], dtype=float)
        else:
            res["n_used"] = int(fin.sum())
            res["note"] = "grid design: results table only (no sensitivity indices)"
        out[name] = res
    run.analysis = out
    return out


def morris_partial(problem, X, Y, *, conf_level=0.95, num_resamples=1000, seed=0) -> dict:
    """Morris μ, μ*, σ and a bootstrap confidence half-width of μ* from the *steps* of the
    trajectories whose two ends are both finite (SALib's analysis needs every point finite).
    A step changes one factor i by Δ (in units of its range); its elementary effect is
    (y_after − y_before)/Δ (Morris 1991; the same definition as SALib's). Equals SALib's μ, μ*
    and σ when every point is finite (tests/test_sweep.py)."""
    from scipy import stats

    k = problem["num_vars"]
    b = np.asarray(problem["bounds"], dtype=float)
    U = (X - b[:, 0]) / (b[:, 1] - b[:, 0])
    ee = [[] for _ in range(k)]
    for t in range(len(Y) // (k + 1)):
        sl = slice(t * (k + 1), (t + 1) * (k + 1))
        u, y = U[sl], Y[sl]
        for j in range(k):
            d = u[j + 1] - u[j]
            i = int(np.argmax(np.abs(d)))
            if np.isfinite(y[j]) and np.isfinite(y[j + 1]):
                ee[i].append((y[j + 1] - y[j]) / d[i])
    rng = np.random.default_rng(seed)
    z = stats.norm.ppf(0.5 + conf_level / 2)
    out = {"mu": [], "mu_star": [], "sigma": [], "mu_star_conf": [], "n_effects": []}
    for e in ee:
        e = np.asarray(e, dtype=float)
        n = e.size
        out["n_effects"].append(n)
        out["mu"].append(e.mean() if n else np.nan)
        out["mu_star"].append(np.abs(e).mean() if n else np.nan)
        out["sigma"].append(e.std(ddof=1) if n > 1 else np.nan)
        boot = (np.abs(e)[rng.integers(0, n, (num_resamples, n))].mean(axis=1) if n else [np.nan])
        out["mu_star_conf"].append(z * np.std(boot, ddof=1) if n > 1 else np.nan)
    res = {key: np.asarray(v, dtype=float) for key, v in out.items() if key != "n_effects"}
    res["n_effects"] = out["n_effects"]
    res["n_used"] = int(sum(out["n_effects"]))
    return res


def sobol_partial(problem, Y, *, calc_second_order=False, conf_level=0.95, num_resamples=1000,
                  seed=0) -> dict:
    """Sobol S1 and ST with bootstrap confidence half-widths from a Saltelli design's outputs
    ``Y`` (SALib's row order: per base sample j the rows A_j, AB_j1 … AB_jk, [BA_j1 … BA_jk,] B_j)
    where some are non-finite. SALib's estimators (Saltelli et al. 2010: S1_i = mean(f(B)·(f(AB_i)
    − f(A))) / V, ST_i = mean((f(A) − f(AB_i))²) / 2V, V the variance of the f(A), f(B) used), on
    the output centred and scaled by the mean and standard deviation of its finite values (as
    SALib centres and scales all of Y), applied per factor i to the base samples whose f(A_j),
    f(B_j) and f(AB_ji) are all finite; the interval as SALib's (z · the standard deviation of the
    estimate over ``num_resamples`` resamples of those base samples, seeded by ``seed``). Equals
    SALib's S1, ST and intervals when every point is finite (tests/test_sweep_sobol.py).

    What it estimates: the indices of the output over the base samples where it is defined — a
    screening of that region, not a variance decomposition of the whole design (the region is
    not a product of the factors' ranges, so the factors restricted to it are not independent).
    ``n_base``: the base samples used per factor."""
    from scipy import stats

    k = problem["num_vars"]
    step = 2 * k + 2 if calc_second_order else k + 2
    Y = np.asarray(Y, dtype=float)
    if Y.size % step:
        raise ValueError(f"{Y.size} outputs are not a Saltelli design of {k} factors "
                         f"({step} rows per base sample)")
    fin = np.isfinite(Y)
    Yn = np.full_like(Y, np.nan)
    Yn[fin] = (Y[fin] - Y[fin].mean()) / Y[fin].std()
    A, B = Yn[0::step], Yn[step - 1::step]
    z = stats.norm.ppf(0.5 + conf_level / 2)

    eps = np.finfo(float).eps

    # SALib's rules: A ∪ B without spread (to eps) gives 0, and a variance ≤ eps gives 0
    def s1(a, ab, b):
        if np.ptp(np.r_[a, b]) <= eps:
            return np.zeros(np.shape(a)[1:])
        v = np.var(np.r_[a, b], axis=0)
        return np.divide(np.mean(b * (ab - a), axis=0), v, out=np.zeros_like(v), where=v > eps)

    def st(a, ab, b):
        if np.ptp(np.r_[a, b]) <= eps:
            return np.zeros(np.shape(a)[1:])
        v = np.var(np.r_[a, b], axis=0)
        return np.divide(0.5 * np.mean((a - ab) ** 2, axis=0), v, out=np.zeros_like(v),
                         where=v > eps)

    out = {key: np.full(k, np.nan) for key in ("S1", "S1_conf", "ST", "ST_conf")}
    n_base = []
    for i in range(k):
        AB = Yn[i + 1::step]
        use = np.isfinite(A) & np.isfinite(B) & np.isfinite(AB)
        a, ab, b = A[use], AB[use], B[use]
        n = int(use.sum())
        n_base.append(n)
        if n < 2:
            continue
        # the resamples SALib draws (the same generator and call when seeded, so equal to its
        # intervals on a complete design)
        r = (np.random.default_rng(seed).integers(n, size=(n, num_resamples)) if seed
             else np.random.default_rng().integers(n, size=(n, num_resamples)))
        out["S1"][i], out["ST"][i] = s1(a, ab, b), st(a, ab, b)
        const = np.ptp(np.r_[a[r], b[r]]) == 0
        out["S1_conf"][i] = 0.0 if const else z * s1(a[r], ab[r], b[r]).std(ddof=1)
        out["ST_conf"][i] = 0.0 if const else z * st(a[r], ab[r], b[r]).std(ddof=1)
    out["n_base"] = n_base
    out["n_used"] = int(sum(n_base))
    return out


def base_counts(finite, k: int, calc_second_order: bool = False) -> list[int]:
    """Per factor i, the base samples of a Saltelli design (SALib's row order) whose A, B and
    AB_i rows are all finite (``finite``: a bool per point): what :func:`sobol_partial` uses."""
    step = 2 * k + 2 if calc_second_order else k + 2
    f = np.asarray(finite, dtype=bool).reshape(-1, step)
    return [int((f[:, 0] & f[:, step - 1] & f[:, i + 1]).sum()) for i in range(k)]


#: the smallest nested prefix of a Sobol design whose indices :func:`sobol_convergence` gives (16
#: base samples: below it an interval from 1000 resamples of a handful of samples says little)
CONVERGENCE_FROM = 16


def sobol_convergence(run, *, start: int = CONVERGENCE_FROM, conf_level: float = 0.95,
                      num_resamples: int = 1000) -> dict:
    """ST and its interval on every nested prefix of a first-order Sobol design: {output: {N':
    (ST, ST_conf)}} for N' = start, 2·start, …, N. The first N' base samples are the design of N'
    (nested), so each prefix gets that smaller design's analysis (:func:`sobol_partial`, SALib's
    estimators and resamples; equal to SALib's where every point is finite), seeded as
    :func:`analyse` seeds the full one. {} for a design with second order or fewer than 2·start
    base samples."""
    sp = run.spec
    if getattr(sp, "method", None) != "sobol" or sp.calc_second_order or sp.n < 2 * start:
        return {}
    step = len(sp.factors) + 2
    sizes = [start * 2 ** j for j in range(64) if start * 2 ** j <= sp.n]
    out = {}
    for o in sp.outputs:
        y = run.Y(o)
        out[o] = {}
        for m in sizes:
            r = sobol_partial(sp.problem, y[:m * step], seed=sp.seed, conf_level=conf_level,
                              num_resamples=num_resamples)
            out[o][m] = (np.asarray(r["ST"], dtype=float), np.asarray(r["ST_conf"], dtype=float))
    return out


def convergence_table(run, conv: dict) -> list[dict]:
    """The rows of indices_convergence.csv: output, factor, base samples N', ST, ST_conf."""
    names = [f.name for f in run.spec.factors]
    return [{"output": o, "factor": f, "base_samples": m, "ST": float(st[i]),
             "ST_conf": float(ci[i])}
            for o, by in conv.items() for m, (st, ci) in sorted(by.items())
            for i, f in enumerate(names)]


def second_order_table(analysis: dict) -> list[dict]:
    """One row per (output, factor pair) with S2 and its confidence half-width (a Sobol design
    with ``calc_second_order``)."""
    rows = []
    for outp, res in analysis.items():
        if "S2" not in res:
            continue
        names = res["names"]
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                rows.append({"output": outp, "factor_i": names[i], "factor_j": names[j],
                             "S2": float(res["S2"][i, j]), "S2_conf": float(res["S2_conf"][i, j])})
    return rows


_COLS = {"morris": ("mu_star", "mu_star_conf", "sigma", "mu"),
         "sobol": ("S1", "S1_conf", "ST", "ST_conf"), "random": ("S1", "S1_conf"),
         "lhs": ("S1", "S1_conf"), "grid": ()}


def indices_table(analysis: dict) -> list[dict]:
    """One row per (output, factor) with the index columns of the method."""
    rows = []
    for outp, res in analysis.items():
        cols = [c for c in _COLS[res["method"]] if c in res]
        for i, n in enumerate(res["names"]):
            rows.append({"output": outp, "factor": n,
                         **{c: float(res[c][i]) for c in cols}, "n_used": res.get("n_used"),
                         **({"n_base": res["n_base"][i]} if "n_base" in res else {}),
                         "note": res["note"]})
    return rows


#: the index axis of a Sobol or RBD-FAST panel when an estimate's interval reaches beyond it
INDEX_YLIM = (-0.3, 1.5)
#: how many factors a Morris panel names (the largest μ*)
LABELLED_FACTORS = 6
#: the unit of a sweep output, from its name's suffix (the outputs' names carry their units)
_UNIT_SUFFIXES = (("_1_s", "1/s"), ("_W", "W"), ("_N", "N"), ("_s", "s"))


def output_unit(name: str) -> str:
    if name == "max_re_lambda":
        return "1/s"
    for suf, unit in _UNIT_SUFFIXES:
        if name.endswith(suf):
            return unit
    return "1"


def plot_indices(analysis: dict, path) -> Path | None:
    """Morris: μ* (with its confidence interval) against σ per output; Sobol: S1 and ST bars with
    confidence intervals; RBD-FAST: S1 bars. One panel per output."""
    panels = [(o, r) for o, r in analysis.items() if any(c in r for c in ("mu_star", "S1"))]
    if not panels:
        return None
    plt = pyplot()
    ncol = min(3, len(panels))
    nrow = math.ceil(len(panels) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 4.2 * nrow), squeeze=False)
    for ax, (outp, r) in zip(axes.flat, panels):
        names = r["names"]
        unit = output_unit(outp)
        if "mu_star" in r and not np.any(np.nan_to_num(np.asarray(r["mu_star"], float)) > 0):
            # a degenerate panel (issue 29): the output does not move over the design
            ax.text(0.5, 0.5, f"{outp}: no factor moves it\n(every μ* is 0 or undefined)",
                    ha="center", va="center", fontsize=8, transform=ax.transAxes)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(outp, fontsize=8)
            continue
        if "mu_star" in r:
            mu, sg = np.asarray(r["mu_star"]), np.asarray(r["sigma"])
            one = np.isfinite(mu) & ~np.isfinite(sg)     # a single effect: σ undefined, at 0
            ok = np.isfinite(mu) & np.isfinite(sg)
            ax.errorbar(mu[ok], sg[ok], xerr=np.nan_to_num(np.asarray(r["mu_star_conf"])[ok]),
                        fmt="o", ms=4, capsize=2, lw=0.8)
            if one.any():
                ax.plot(mu[one], np.zeros(one.sum()), "x", ms=6, color="C3",
                        label="one effect (σ undefined)")
                ax.legend(fontsize=6, loc="upper left")
            # names of the LABELLED_FACTORS largest μ* only, staggered: all of them overlapped
            # near the origin (issue 29); indices.md lists every factor
            order = [i for i in np.argsort(-np.nan_to_num(mu, nan=-1.0))
                     if np.isfinite(mu[i])][:LABELLED_FACTORS]
            for rank, i in enumerate(order):
                y = 0.0 if one[i] else sg[i]
                if np.isfinite(y):
                    ax.annotate(names[i].replace("readings.", "r."), (mu[i], y), fontsize=6,
                                xytext=(4, 3 + 7 * (rank % 3)), textcoords="offset points",
                                arrowprops=dict(arrowstyle="-", lw=0.4, color="0.5"))
            lim = max(np.nanmax(mu), np.nanmax(np.where(one, 0.0, sg))) * 1.1 or 1
            ax.plot([0, lim], [0, lim], "k:", lw=0.6)
            ax.set_xlabel(f"μ* (mean |elementary effect|, {unit})")
            ax.set_ylabel(f"σ (spread of effects, {unit})")
        else:
            x = np.arange(len(names))
            w = 0.4 if "ST" in r else 0.8
            # factors by decreasing ST (S1 for RBD-FAST), undefined ones last
            key = np.nan_to_num(np.asarray(r["ST" if "ST" in r else "S1"], float), nan=-np.inf)
            o = np.argsort(-key, kind="stable")
            ax.bar(x - (w / 2 if "ST" in r else 0), np.asarray(r["S1"])[o], w,
                   yerr=np.nan_to_num(np.asarray(r["S1_conf"])[o]), capsize=2, label="S1")
            if "ST" in r:
                ax.bar(x + w / 2, np.asarray(r["ST"])[o], w,
                       yerr=np.nan_to_num(np.asarray(r["ST_conf"])[o]), capsize=2, label="ST")
            ax.axhline(0.0, color="k", lw=0.5)
            # an index is a share of the variance (0 … 1): an interval far beyond is the
            # estimator's noise (1/τm's heavy tail gives 1e8) and would flatten every bar
            ends = np.concatenate([np.asarray(r[c], float) + sgn * np.nan_to_num(
                np.asarray(r.get(c + "_conf", 0.0), float)) for c in ("S1", "ST") if c in r
                for sgn in (-1, 1)])
            ends = ends[np.isfinite(ends)]
            lo, hi = INDEX_YLIM
            if ends.size and (ends.min() < lo or ends.max() > hi):
                ax.set_ylim(lo, hi)
                ax.text(0.02, 0.96, f"axis clipped to {lo:g} … {hi:g}", transform=ax.transAxes,
                        fontsize=7, va="top", color="C3")
            ax.set_xticks(x, [names[i].replace("readings.", "r.") for i in o], rotation=60,
                          fontsize=7, ha="right")
            ax.set_ylabel("index (1: share of the variance)")
            ax.legend(fontsize=7)
        if "n_base" in r and "n_effects" not in r:
            nb = r["n_base"]
            title = outp + (f" ({min(nb)}–{max(nb)} base samples with finite ends)"
                            if r["note"] and "non-finite" in r["note"] else f" (N = {max(nb)})")
        else:
            title = outp + (f" ({r['n_used']} effects from finite steps)" if "n_effects" in r
                            else "")
        ax.set_title(title, fontsize=8)
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    fig.tight_layout()
    save(fig, Path(path))
    return Path(path)


def level_fractions(run, output: str) -> dict:
    """The mean of a 0/1 ``output`` (e.g. ``stable``) at each value each factor takes over the
    design (a Morris design visits a grid of ``levels`` values per factor; categorical factors by
    level name): {factor: [(value, mean over the finite points there, number of finite points)]},
    values in the factor's order (range factors ascending, levels as listed). Points where the
    output is NaN are left out of both counts."""
    Y = run.Y(output)
    fin = np.isfinite(Y)
    out = {}
    for j, f in enumerate(run.spec.factors):
        vals = [f.value(float(u)) for u in run.X[:, j]]
        keys = list(f.levels) if f.levels else sorted({round(float(v), 12) for v in vals})
        col = [v if f.levels else round(float(v), 12) for v in vals]
        rows = []
        for key in keys:
            m = np.array([c == key for c in col]) & fin
            if m.any() or f.levels:
                rows.append((key, float(Y[m].mean()) if m.any() else math.nan, int(m.sum())))
        out[f.name] = rows
    return out


def plot_fractions(run, outputs, path, *, factors=None) -> Path:
    """One panel per factor (``factors``, default all): the mean of each 0/1 output of
    ``outputs`` against the factor's value (:func:`level_fractions`)."""
    plt = pyplot()
    fr = {o: level_fractions(run, o) for o in outputs}
    names = list(factors) if factors is not None else [f.name for f in run.spec.factors]
    ncol = min(4, len(names))
    nrow = math.ceil(len(names) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 2.7 * nrow), squeeze=False)
    for ax, name in zip(axes.flat, names):
        for i, o in enumerate(outputs):
            rows = fr[o][name]
            x = np.arange(len(rows))
            ax.plot(x, [r[1] for r in rows], "o-", ms=4, lw=1, color=f"C{i}", label=o)
            ax.set_xticks(x, [str(r[0]) if isinstance(r[0], str) else f"{r[0]:.3g}" for r in rows],
                          fontsize=6, rotation=30 if any(isinstance(r[0], str) for r in rows)
                          else 0)
        ax.set_ylim(-0.03, 1.03)
        ax.set_title(name.replace("readings.", "r."), fontsize=8)
        ax.tick_params(labelsize=6)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=6, loc="best")
    fig.tight_layout()
    save(fig, Path(path))
    return Path(path)


def write_outputs(run, out_dir, *, plots: bool = True) -> Path:
    """The outputs of ``run`` (:class:`spine_ref.studies.sweep.SweepRun`) in ``out_dir``: results.csv
    (every point of the design's store rows), indices.csv, indices.md, indices.png, sweep.json
    (spec, code version, counts, wall time). Atomic writes."""
    from tabulate import tabulate

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    export_rows([run.rows[k] for k in dict.fromkeys(run.keys) if k in run.rows], out / "results.csv")
    if not run.analysis:
        analyse(run)
    table = indices_table(run.analysis)
    if table:
        cols = list(dict.fromkeys(c for r in table for c in r))
        atomic_write_csv(out / "indices.csv", table, cols)
        md = tabulate([{c: r.get(c) for c in cols if c != "note"} for r in table],
                      headers="keys", tablefmt="github", floatfmt=".4g")
        notes = sorted({f"{r['output']}: {r['note']}" for r in table if r["note"]})
        atomic_write(out / "indices.md", lambda p: p.write_text(
            md + "\n" + "".join(f"\n* {n}" for n in notes) + "\n", encoding="utf-8"))
    s2 = second_order_table(run.analysis)
    if s2:
        atomic_write_csv(out / "indices_second_order.csv", s2)
    conv = run.convergence = run.convergence or sobol_convergence(run)
    if conv:   # how the total indices settle over the nested prefixes N' = 16, 32, … N
        atomic_write_csv(out / "indices_convergence.csv", convergence_table(run, conv))
    if plots:
        plot_indices(run.analysis, out / "indices.png")
    verdicts = {}
    for k in run.keys:
        v = run.rows.get(k, {}).get("verdict")
        verdicts[str(v)] = verdicts.get(str(v), 0) + 1
    summary = {"name": run.spec.name, "source": run.spec.source, "method": run.spec.method,
               "n": run.spec.n, "levels": run.spec.levels, "seed": run.spec.seed,
               **({"calc_second_order": run.spec.calc_second_order}
                  if run.spec.method == "sobol" else {}),
               "factors": [f.__dict__ for f in run.spec.factors], "base": run.spec.base,
               "code_version": run.version, "points": len(run.keys),
               "distinct_points": len(set(run.keys)), "computed_now": run.computed,
               "from_store": run.reused, "wall_s": run.wall_s, "complete": run.complete,
               "load_1min": run.load or None, "verdicts": verdicts}
    atomic_write(out / "sweep.json", lambda p: p.write_text(
        json.dumps(summary, indent=2, default=list), encoding="utf-8"))
    return out
