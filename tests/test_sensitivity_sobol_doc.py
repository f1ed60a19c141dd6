"""The generated Sobol region of docs/sensitivity.md says what its run found (issue 28): the
per-point results the run wrote (docs/sensitivity_<NAME>_results.csv) are the design of
tools/sweeps/<NAME>.toml, and the verdict counts, stability classes and every S1 and ST in the
text are recomputed here from that file — with the estimators written out by hand (Saltelli et
al. 2010's S1, Jansen's ST, as SALib defines them), not with SALib's or the tool's code —; the
tables equal the committed indices file; the comparison with the Morris screening is recomputed
from the two indices files; the timing line and the projection to the issue's target are the
run record's; and each finding below the region is checked against the indices."""
from __future__ import annotations

import csv
import itertools
import json
import math
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from doc_tables import csv_rows, generated_region, num, printed_close, table_after
from spine_ref.analysis.optimality import SAME_OPTIMUM_REL
from spine_ref.analysis.optimize import FMINCON_DEFAULTS, RESCUE_TIGHTENING
from spine_ref.studies.sweep import design_matrix, load_spec

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "sensitivity.md"
_m = re.search(r"<!-- generated:(wide_sobol_\d+):start -->", DOC.read_text(encoding="utf-8"))
NAME = _m.group(1) if _m else "wide_sobol_none"
RESULTS = ROOT / "docs" / f"sensitivity_{NAME}_results.csv"
INDICES = ROOT / "docs" / f"sensitivity_{NAME}_indices.csv"
RUN = ROOT / "docs" / f"sensitivity_{NAME}_run.json"
MORRIS = ROOT / "docs" / "sensitivity_wide_morris_1000_indices.csv"
SPEC = ROOT / "tools" / "sweeps" / f"{NAME}.toml"
#: the text prints 3 significant digits (floatfmt ".3g"): a printed x is within half a unit of
#: its third digit, 5e-3 relative, of the value; values near 0 print as e.g. "-0.000412", so an
#: absolute 5e-4 of the largest index (1) covers the round-off of the printed small ones
REL, ABS = 5e-3, 5e-6
#: the results file keeps 10 significant digits: indices recomputed from it agree with the run's
#: (full-precision) indices to ≈ 1e-9 relative (more where a few base samples with a tiny spread
#: make an index large: 1/τm's disc-stiffness S1 of order 1e4 agrees to 1.4e-10 relative);
#: 1e-7 relative (absolute below 1) leaves two orders of margin
FROM_FILE = 1e-7
BINARY = ("stable", "stable_equilibrium", "equilibrium_feasible")
#: the issue's target: N = 1024 with second order (N·(2k + 2) scenarios) in 30 min on 2 workers
TARGET_N, TARGET_S, WORKERS = 1024, 1800, 2

pytestmark = pytest.mark.skipif(not RESULTS.exists(), reason="the Sobol sweep has not been run")


def _region():
    return generated_region(DOC, NAME)


def _rows():
    return csv_rows(RESULTS)


def _close(printed, value):
    return printed_close(printed, value, REL, ABS)


def _indices():
    with open(INDICES, newline="", encoding="utf-8") as fh:
        out = {}
        for r in csv.DictReader(fh):
            out.setdefault(r["output"], {})[r["factor"]] = {k: num(r[k]) for k in
                                                           ("S1", "S1_conf", "ST", "ST_conf")}
        return out


def _morris():
    with open(MORRIS, newline="", encoding="utf-8") as fh:
        out = {}
        for r in csv.DictReader(fh):
            out.setdefault(r["output"], {})[r["factor"]] = num(r["mu_star"])
        return out


def by_hand(y, k):
    """S1, ST per factor and the base samples used, from outputs y in SALib's Saltelli order (per
    base sample: A, AB_1 … AB_k, B). The output is centred and scaled by the mean and standard
    deviation of its finite values; for factor i the base samples with A, B and AB_i finite give
    V = var(A ∪ B), S1 = mean(B·(AB_i − A))/V (Saltelli et al. 2010), ST = mean((A − AB_i)²)/2V
    (Jansen 1999); 0 where A ∪ B has no spread."""
    y = np.asarray(y, dtype=float)
    f = np.isfinite(y)
    z = (y - y[f].mean()) / y[f].std()
    blk = z.reshape(-1, k + 2)
    A, B = blk[:, 0], blk[:, -1]
    S1, ST, n = [], [], []
    for i in range(k):
        AB = blk[:, i + 1]
        u = np.isfinite(A) & np.isfinite(B) & np.isfinite(AB)
        a, b, ab = A[u], B[u], AB[u]
        V = np.concatenate([a, b]).var()
        flat = np.ptp(np.concatenate([a, b])) == 0 if a.size else True
        # no spread in A ∪ B (SALib's rule, and sobol_partial's): the index is 0
        S1.append(0.0 if flat else np.mean(b * (ab - a)) / V)
        ST.append(0.0 if flat else 0.5 * np.mean((a - ab) ** 2) / V)
        n.append(int(u.sum()))
    return np.array(S1), np.array(ST), n


def test_results_file_is_the_design_of_the_spec():
    sp = load_spec(SPEC)
    X = design_matrix(sp)
    rows = _rows()
    assert sp.method == "sobol" and not sp.calc_second_order
    assert len(rows) == len(X) == sp.n_points == sp.n * (len(sp.factors) + 2)
    for r, u in zip(rows, X):
        for f, x in zip(sp.factors, u):
            v = f.value(float(x))
            assert (r[f.name] == v) if f.levels else float(r[f.name]) == pytest.approx(v, abs=1e-12)


def test_the_run_is_the_issues_design_in_nested_parts():
    """What "How it is made" says: wide_sobol_1024 is the issue's design (N = 1024 with second
    order, 26 624 points); wide_sobol_1024_first holds exactly its A, AB_i and B rows; and the
    analysed design is the first N base samples of that first part, point for point."""
    sweeps = ROOT / "tools" / "sweeps"
    full, first, sp = (load_spec(sweeps / "wide_sobol_1024.toml"),
                       load_spec(sweeps / "wide_sobol_1024_first.toml"), load_spec(SPEC))
    k = len(full.factors)
    assert full.n == TARGET_N and full.calc_second_order and full.n_points == 26_624
    assert first.n == TARGET_N and not first.calc_second_order
    assert full.factors == first.factors == sp.factors and full.base == first.base == sp.base
    X2 = design_matrix(full).reshape(TARGET_N, 2 * k + 2, k)
    X1 = design_matrix(first)
    B1 = X1.reshape(TARGET_N, k + 2, k)
    assert np.array_equal(X2[:, :k + 1], B1[:, :k + 1]) and np.array_equal(X2[:, -1], B1[:, -1])
    Xp = design_matrix(sp)
    assert np.array_equal(Xp, X1[:len(Xp)])


def test_the_wide_screening_factors_and_outputs():
    """The Sobol design varies the wide screening's 12 factors over the same ranges and levels,
    from the same base, with the same outputs."""
    sp, mo = load_spec(SPEC), load_spec(ROOT / "tools" / "sweeps" / "wide_morris_1000.toml")
    assert sp.factors == mo.factors and sp.base == mo.base
    assert sp.outputs == mo.outputs + ("tau_m_percentile",)


def _ranks_by_hand(t):
    """Per value of t that is not NaN: how many values are below it and how many equal it, and
    its percentile (midrank − ½)/n, midrank = below + (equal + 1)/2 (NaN where t is)."""
    ok = ~np.isnan(t)
    v = np.sort(t[ok])
    below = np.searchsorted(v, t[ok], side="left")
    equal = np.searchsorted(v, t[ok], side="right") - below
    p = np.full(t.shape, math.nan)
    p[ok] = (below + (equal + 1) / 2 - 0.5) / ok.sum()
    return ok, equal, p


def test_the_percentile_of_tau_m_by_hand():
    """tau_m_percentile in the results file is τm's percentile among the design's points,
    (midrank − ½)/n over the points with a τm (τm = ∞ ties at the top), NaN where τm is: here
    with the ranks counted by hand (below, equal) from the file's τm column. A percentile off by
    one rank (1/n) where τm has no equal fails."""
    rows = _rows()
    t = np.array([num(r["tau_m_s"]) for r in rows])
    p = np.array([num(r["tau_m_percentile"]) for r in rows])
    ok, equal, hand = _ranks_by_hand(t)
    assert np.array_equal(np.isnan(p), ~ok)
    # midrank = below + (equal + 1)/2. The file keeps 10 significant digits: values equal there
    # but not in the run (two scenarios that differ only in a reading the delay margin does not
    # use give τm equal to round-off) are ranked apart by the run, each within its group of
    # `equal` ranks, so at most (equal − 1)/2n from the group's mean; a value with no equal in
    # the file has its own rank exactly (to the file's 10 digits)
    n = int(ok.sum())
    off = np.abs(p[ok] - hand[ok])
    assert np.all(off <= (equal - 1) / (2 * n) + 1e-9), off.max()
    assert np.all(off[equal == 1] <= 1e-9)
    assert np.all(p[ok][np.isinf(t[ok])] == p[ok].max()) and 0 < p[ok].min() < p[ok].max() < 1


def test_verdict_counts_and_stability_classes():
    rows, text = _rows(), _region()
    line = next(ln for ln in text.splitlines() if ln.startswith("Verdicts over the design: "))
    assert dict((k, int(v)) for k, v in re.findall(r"(\w+): (\d+)", line)) == dict(
        Counter(r["verdict"] for r in rows))
    cls = Counter()
    for r in rows:
        eq, st, p = (num(r["equilibrium_feasible"]), num(r["stable_equilibrium"]),
                     num(r["power_W"]))
        if eq == 0:
            cls["no equilibrium"] += 1
        elif st == 0:
            cls["no stable one found"] += 1
        elif math.isnan(p):
            cls["no optimum from the power starts"] += 1
        else:
            cls[f"verdict {r['verdict']}"] += 1
    line = next(ln for ln in text.splitlines() if ln.startswith("Stability classes"))
    printed = {k.strip(): int(v) for k, v in
               re.findall(r"([^:;]+): (\d+)", line.split("Stability classes: ", 1)[1])}
    for key, n in cls.items():
        assert [v for kk, v in printed.items() if kk.endswith(key)] == [n], (key, printed)
    assert sum(printed.values()) == len(rows)


def test_every_index_in_the_text_by_hand_from_the_results():
    sp = load_spec(SPEC)
    k = len(sp.factors)
    rows, text, ix = _rows(), _region(), _indices()
    for o in sp.outputs:
        y = [num(r[o]) for r in rows]
        if o in BINARY:     # finite everywhere: every base sample is used
            assert all(math.isfinite(v) for v in y), o
        S1, ST, n = by_hand(y, k)
        table = table_after(text, f"**{o}** (")
        assert {t["factor"] for t in table} == {f.name for f in sp.factors}, o
        for t in table:
            i = [f.name for f in sp.factors].index(t["factor"])
            assert int(t["base samples"]) == n[i], (o, t)
            assert _close(t["S1"], S1[i]) and _close(t["ST"], ST[i]), (o, t, S1[i], ST[i])
            ref = ix[o][t["factor"]]
            for key, v in (("S1", S1[i]), ("ST", ST[i])):
                assert abs(ref[key] - v) <= FROM_FILE * max(1.0, abs(v)), (o, t["factor"], key)
            for col, key in (("S1 95% CI ±", "S1_conf"), ("ST 95% CI ±", "ST_conf")):
                assert _close(t[col], ref[key]), (o, t["factor"], col)
        # the table is ordered by ST, largest first
        sts = [float(t["ST"]) for t in table]
        assert sts == sorted(sts, reverse=True), o


def test_timing_line_and_the_target_are_the_run_record():
    """The run record against the text; the issue's target (N ≥ 1024 with second order, 30 min
    on 2 workers) is said to be not reached, with the projection from the measured mean CPU
    time per scenario recomputed here from the per-point CPU times of the results file."""
    s = json.loads(RUN.read_text(encoding="utf-8"))
    sp, rows, text = load_spec(SPEC), _rows(), _region()
    assert s["points"] == len(rows) and s["workers"] == WORKERS
    assert s["verdicts"] == dict(Counter(r["verdict"] for r in rows))
    by = s.get("computed_by")
    if by:   # a nested prefix of a larger design's run: that run's record, these rows' wall span
        assert [c["rows_in_this_design"] for c in by] == [s["distinct_points"]]
        assert s["wall_s"] == s["rows_span_s"] and s["workers"] == by[0]["workers"]
        assert (f"every one computed by the run of `{by[0]['sweep']}` (tools/sweeps/"
                f"{by[0]['sweep']}.toml, whose first {sp.n} base samples these are") in text
        assert f"Wall span of these rows in that run: {s['wall_s']:.0f} s on {s['workers']} local" \
            f" Dask workers at nice {by[0]['nice']}" in text
    else:
        assert f"Wall time of the computing run: {s['wall_s']:.0f} s on {s['workers']} local" in text
    assert s["load"] in text
    # the distinct scenarios' CPU times: one per distinct factor combination of the file
    seen = {}
    for r in rows:
        seen.setdefault(tuple(r[f.name] for f in sp.factors), float(r["cpu_s"]))
    assert len(seen) == s["distinct_points"]
    mean = sum(seen.values()) / len(seen)
    # the file keeps the ms: the mean of rounded times is within 0.5 ms of the record's
    assert abs(mean - s["rows_mean_cpu_s"]) <= 5e-4
    assert f"CPU time per scenario on its worker thread: {s['rows_mean_cpu_s']:.2f} s on average" in text
    k = len(sp.factors)
    full = TARGET_N * (2 * k + 2)
    assert full == 26_624 and full >= 26_000          # the issue's "≥ 26 000 scenarios"
    hours = full * s["rows_mean_cpu_s"] / WORKERS / 3600
    need = TARGET_S * WORKERS / full
    line = next(ln for ln in text.splitlines() if ln.startswith("**The issue's target is not"))
    assert f"that is {hours:.1f} h" in line and f"≤ {need:.3f} s per scenario" in line
    assert hours * 3600 > TARGET_S                    # not reached: the text says so
    assert sp.n < TARGET_N


def _midranks(v):
    """Ranks 1 … n of v ascending, tied values at the mean of their ranks."""
    v = np.asarray(v, dtype=float)
    r = np.empty(len(v))
    for x in set(v.tolist()):
        at = np.flatnonzero(v == x)
        below = int(np.sum(v < x))
        r[at] = below + (len(at) + 1) / 2
    return r


def _ranks(d):
    fs = [f for f in d if math.isfinite(d[f])]
    return {f: i + 1 for i, f in enumerate(sorted(fs, key=lambda f: -d[f]))}


def test_the_comparison_with_morris_by_hand():
    """Spearman's ρ from the ranks of ST and of the Morris μ*, the three largest by each, the
    factors whose ST interval is above 0, and the pairs the two order oppositely (and how many of
    them the ST intervals separate), per output — recomputed from the two indices files."""
    ix, mo, text = _indices(), _morris(), _region()
    table = table_after(text, "Agreement with the Morris screening")
    assert {t["output"] for t in table} == set(ix) & set(mo)
    for t in table:
        o = t["output"]
        st = {f: v["ST"] for f, v in ix[o].items()}
        c = {f: v["ST_conf"] for f, v in ix[o].items()}
        mu = mo[o]
        common = [f for f in st if math.isfinite(st[f]) and math.isfinite(mu[f])]
        x, y = _midranks([st[f] for f in common]), _midranks([mu[f] for f in common])
        if np.ptp(x) == 0 or np.ptp(y) == 0:
            assert t["ρ (ST, μ*)"] == "nan", (o, t)
        else:   # Spearman's ρ: Pearson's correlation of the (mid)ranks
            x, y = x - x.mean(), y - y.mean()
            rho = float(np.sum(x * y) / math.sqrt(np.sum(x * x) * np.sum(y * y)))
            # printed with 2 decimals
            assert abs(float(t["ρ (ST, μ*)"]) - rho) <= 0.005 + 1e-12, (o, t, rho)
        for col, d in (("top 3 by ST", st), ("top 3 by μ*", mu)):
            pos = {f: v for f, v in d.items() if v > 0}
            r = _ranks(pos)
            assert t[col] == (", ".join(sorted(r, key=r.get)[:3]) or "none"), (o, col)
        assert int(t["ST interval above 0"]) == sum(st[f] - c[f] > 0 for f in st), o
        pos = [c[f] for f in st if st[f] > 0]
        if pos:   # printed with 2 decimals
            assert abs(float(t["median ST 95% CI ± (ST > 0)"]) - float(np.median(pos))) <= 0.005 + 1e-12, o
        else:
            assert t["median ST 95% CI ± (ST > 0)"] == "nan", o
        pairs = [(f, g) for f, g in itertools.combinations(common, 2)
                 if (st[f] - st[g]) * (mu[f] - mu[g]) < 0]
        assert int(t["pairs ordered oppositely"]) == len(pairs), o
        assert int(t["of them resolved by the ST intervals"]) == sum(
            abs(st[f] - st[g]) > c[f] + c[g] for f, g in pairs), o


def _rho(x, y):
    """Spearman's ρ by hand (Pearson's correlation of the midranks); NaN for a constant one."""
    x, y = _midranks(x), _midranks(y)
    if np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    x, y = x - x.mean(), y - y.mean()
    return float(np.sum(x * y) / math.sqrt(np.sum(x * x) * np.sum(y * y)))


def _st_half_width(y, k, i, seed, resamples=1000):
    """The 95 % half-width of factor i's ST by hand: 1.96 · the standard deviation of the
    estimate over ``resamples`` resamples (with replacement) of its usable base samples, drawn
    as SALib draws them (numpy's default_rng(seed).integers(n, size=(n, resamples)))."""
    y = np.asarray(y, dtype=float)
    f = np.isfinite(y)
    z = (y - y[f].mean()) / y[f].std()
    blk = z.reshape(-1, k + 2)
    A, B, AB = blk[:, 0], blk[:, -1], blk[:, i + 1]
    u = np.isfinite(A) & np.isfinite(B) & np.isfinite(AB)
    a, b, ab = A[u], B[u], AB[u]
    n = a.size
    r = np.random.default_rng(seed).integers(n, size=(n, resamples))
    ar, br, abr = a[r], b[r], ab[r]
    if np.ptp(np.r_[ar, br]) == 0:
        return 0.0
    v = np.var(np.r_[ar, br], axis=0)
    est = np.where(v > np.finfo(float).eps, 0.5 * np.mean((ar - abr) ** 2, axis=0) / v, 0.0)
    return 1.959963984540054 * float(est.std(ddof=1))


def test_how_the_indices_settle_with_n_by_hand():
    """The convergence table: on each nested prefix N' (the first N' base samples of the
    results file), ST by hand, Spearman's ρ with the full design's ST, and the median half-width
    of the factors with ST > 0 at the full N (recomputed with the seeded resamples by hand)."""
    sp = load_spec(SPEC)
    k, step = len(sp.factors), len(sp.factors) + 2
    rows, text = _rows(), _region()
    table = {t["output"]: t for t in table_after(text, "**How the indices settle with N.**")}
    sizes = [16 * 2 ** j for j in range(12) if 16 * 2 ** j <= sp.n]
    assert sizes[-1] == sp.n and len(sizes) >= 2
    assert {c for t in table.values() for c in t} == {"output"} | {
        f"{w} at N' = {m}" for m in sizes for w in ("ρ", "±")}
    for o in sp.outputs:
        y = np.array([num(r[o]) for r in rows])
        _, full, _ = by_hand(y, k)
        t = table[o]
        pos = [i for i in range(k) if full[i] > 0]
        for m in sizes:
            _, st, _ = by_hand(y[:m * step], k)
            rho = _rho(st, full)
            got = t[f"ρ at N' = {m}"]
            assert (got == "nan") if math.isnan(rho) else abs(float(got) - rho) <= 0.005 + 1e-9, \
                (o, m, got, rho)
            if pos:
                hw = float(np.median([_st_half_width(y[:m * step], k, i, sp.seed) for i in pos]))
                assert abs(float(t[f"± at N' = {m}"]) - hw) <= 0.005 + 1e-9, (o, m)
        # the full N against itself: ρ = 1 wherever the ranking varies
        assert t[f"ρ at N' = {sp.n}"] in ("1.00", "nan"), o


def _table(header):
    return {t["output"]: t for t in table_after(_region(), header)}


def test_the_findings_read_the_indices():
    """The bullets of "What the Sobol run says, and what it cannot yet" against the indices files,
    the results file and the generated tables: each claim below is one bullet's."""
    ix, mo = _indices(), _morris()
    comp = _table("Agreement with the Morris")
    conv = _table("**How the indices settle with N.**")
    sp = load_spec(SPEC)
    rows = _rows()

    def st(o):
        return {f: v["ST"] for f, v in ix[o].items()}

    def top3(d):
        return sorted((f for f in d if math.isfinite(d[f]) and d[f] > 0), key=lambda f: -d[f])[:3]
    # smooth outputs rank alike; b and Gd do not move the optimum
    for o in ("power_W", "muscle_force_N"):
        assert float(comp[o]["ρ (ST, μ*)"]) >= 0.9, o
        assert set(top3(st(o))) == set(top3(mo[o])) == {"case", "load_N",
                                                        "readings.load_anterior_m"}, o
        assert ix[o]["b"]["ST"] < 1e-6 and ix[o]["Gd"]["ST"] < 1e-6, o
    # whether an equilibrium exists: the same three leaders in the same order, ρ = 1; the zeros
    o = "equilibrium_feasible"
    assert top3(st(o)) == top3(mo[o]) and comp[o]["ρ (ST, μ*)"] == "1.00"
    zero = {"q", "b", "Gp", "Gd", "disc_stiffness_scale", "readings.stability_at_zero_delay",
            "readings.load_height_m", "readings.load_kind"}
    assert {f for f, v in st(o).items() if v == 0.0} == zero
    assert all(mo[o][f] == 0.0 for f in zero)
    assert sum(num(r[o]) == 0 for r in rows) < len(rows) / 20
    widths = {b: float(comp[b]["median ST 95% CI ± (ST > 0)"]) for b in BINARY}
    assert max(widths, key=widths.get) == o
    # the stability verdicts are mostly interactions: ΣS1 below 1 by more than its combined
    # interval (at least a fifth unexplained; for `stable` within its interval of 0), ΣST above
    # 1.5 at the low end of its combined interval; the single S1 intervals that exclude 0
    for o in ("stable", "stable_equilibrium"):
        s1 = sum(v["S1"] for v in ix[o].values())
        c1 = math.sqrt(sum(v["S1_conf"] ** 2 for v in ix[o].values()))
        sT = sum(st(o).values())
        cT = math.sqrt(sum(v["ST_conf"] ** 2 for v in ix[o].values()))
        assert s1 + c1 < 0.8 and sT - cT > 1.5, (o, s1, c1, sT, cT)
    s1 = [v["S1"] for v in ix["stable"].values()]
    c1 = [v["S1_conf"] for v in ix["stable"].values()]
    assert abs(sum(s1)) <= math.sqrt(sum(c * c for c in c1))
    excl = {(o, f, v["S1"] > 0) for o in ("stable", "stable_equilibrium")
            for f, v in ix[o].items() if abs(v["S1"]) > v["S1_conf"]}
    assert excl == {("stable", "disc_stiffness_scale", True), ("stable_equilibrium", "q", True),
                    ("stable", "Gp", False)}, excl
    # the rankings differ most for `stable` among the stability outputs; q leads both methods
    # for stable_equilibrium, and Morris for `stable`, whose ST leader is the disc stiffness
    # with q second and overlapping
    stab = ("stable", "stable_equilibrium", "equilibrium_feasible", "stability_deficit_1_s")
    assert min(stab, key=lambda o: float(comp[o]["ρ (ST, μ*)"])) == "stable"
    assert top3(st("stable_equilibrium"))[0] == top3(mo["stable_equilibrium"])[0] == "q"
    assert int(comp["stable_equilibrium"]["of them resolved by the ST intervals"]) == 0
    assert top3(mo["stable"])[0] == "q" and top3(st("stable"))[:2] == ["disc_stiffness_scale", "q"]
    d, q = ix["stable"]["disc_stiffness_scale"], ix["stable"]["q"]
    assert d["ST"] - q["ST"] < d["ST_conf"] + q["ST_conf"]
    # "a few" resolved pairs, each with one of the three factors the sub-bullets explain
    resolved = [(f, g) for f, g in itertools.combinations(st("stable"), 2)
                if (st("stable")[f] - st("stable")[g]) * (mo["stable"][f] - mo["stable"][g]) < 0
                and abs(st("stable")[f] - st("stable")[g]) > ix["stable"][f]["ST_conf"]
                + ix["stable"][g]["ST_conf"]]
    assert 1 <= len(resolved) <= 3 == int(comp["stable"]["of them resolved by the ST intervals"])
    assert all({"b", "readings.stability_at_zero_delay", "Gd"} & {f, g} for f, g in resolved)
    # τm's percentile: narrower ST intervals (median ±) than every stability output; half-size
    # prefix ρ > 0.8; ΣS1 − its combined interval > 0.5; Gp, b lead with S1 intervals above 0,
    # Gp's ST interval clear of the third's; the signs of their rank correlations
    o = "tau_m_percentile"
    hw = float(conv[o][f"± at N' = {sp.n}"])
    for other in ("stable", "stable_equilibrium", "equilibrium_feasible",
                  "stability_deficit_1_s", "inv_tau_m_1_s", "max_re_lambda"):
        assert hw < float(conv[other][f"± at N' = {sp.n}"]), other
    assert float(conv[o][f"ρ at N' = {sp.n // 2}"]) > 0.8
    s1 = sum(v["S1"] for v in ix[o].values())
    assert s1 - math.sqrt(sum(v["S1_conf"] ** 2 for v in ix[o].values())) > 0.5
    lead = top3(st(o))
    assert lead[:2] == ["Gp", "b"] and all(ix[o][f]["S1"] > ix[o][f]["S1_conf"] for f in lead[:2])
    assert ix[o]["Gp"]["ST"] - ix[o]["Gp"]["ST_conf"] > ix[o][lead[2]]["ST"] + ix[o][lead[2]]["ST_conf"]
    fig = f"figures/sensitivity_{NAME}_tau_m.png"
    assert f"]({fig})" in _region() and (ROOT / "docs" / fig).is_file()
    pct = np.array([num(r[o]) for r in rows])
    fin = np.isfinite(pct)
    for f, sign in (("Gp", -1), ("b", 1)):
        assert sign * _rho([float(r[f]) for r, u in zip(rows, fin) if u], pct[fin]) > 0, f
    # the crossing frequency at τm rises with Gp and falls with b (where there is one)
    wc = np.array([num(r["omega_c_rad_s"]) for r in rows])
    has = np.isfinite(wc) & (wc > 0)
    for f, sign in (("Gp", 1), ("b", -1)):
        assert sign * _rho([float(r[f]) for r, u in zip(rows, has) if u], wc[has]) > 0, f
    # 1/τm: heavy-tailed, the widest intervals, the least settled and least Morris-like ranking
    y = np.array([num(r["inv_tau_m_1_s"]) for r in rows])
    y = y[np.isfinite(y)]
    assert y.max() > 1000 * np.median(y)
    every = {o: float(comp[o]["median ST 95% CI ± (ST > 0)"]) for o in comp}
    assert max(every, key=every.get) == "inv_tau_m_1_s"
    half = f"ρ at N' = {sp.n // 2}"
    finite = {o: float(t[half]) for o, t in conv.items() if t[half] != "nan"}
    assert min(finite, key=finite.get) == "inv_tau_m_1_s"
    assert min(comp, key=lambda o: float(comp[o]["ρ (ST, μ*)"])) == "inv_tau_m_1_s"
    # how the indices settle: the half-size prefix agrees (ρ > 0.8) for all but 1/τm and the
    # deficit; the deficit is 0 at most finite points, has a tail of many (> 10) times its
    # non-zero median, and its median half-width did not fall from the half-size prefix to N;
    # the intervals of the stability verdicts and max Re λ halve at least from N' = 16 to N
    for o, t in conv.items():
        if o in ("inv_tau_m_1_s", "stability_deficit_1_s"):
            assert float(t[half]) <= 0.8, o
        else:
            assert float(t[half]) > 0.8, o
    y = np.array([num(r["stability_deficit_1_s"]) for r in rows])
    y = y[np.isfinite(y)]
    assert np.mean(y == 0) > 0.5 and y.max() > 10 * np.median(y[y > 0])
    t = conv["stability_deficit_1_s"]
    assert float(t[f"± at N' = {sp.n}"]) >= float(t[f"± at N' = {sp.n // 2}"])
    for o in ("stable", "stable_equilibrium", "max_re_lambda"):
        assert float(conv[o]["± at N' = 16"]) >= 2 * float(conv[o][f"± at N' = {sp.n}"]), o
    # the first two ST intervals overlap: for the stability verdicts, and for power and force
    for o in ("stable", "stable_equilibrium", "power_W", "muscle_force_N"):
        f1, f2 = top3(st(o))[:2]
        assert ix[o][f1]["ST"] - ix[o][f2]["ST"] < ix[o][f1]["ST_conf"] + ix[o][f2]["ST_conf"], o


MORRIS_RESULTS = ROOT / "docs" / "sensitivity_wide_morris_1000_results.csv"


def _changes(rows, names, factor):
    """Morris: the steps (the points before and after) of ``factor`` in the trajectories of
    len(names) + 1 points; each step moves one factor."""
    out, k = [], len(names)
    for t in range(len(rows) // (k + 1)):
        tr = rows[t * (k + 1):(t + 1) * (k + 1)]
        for a, b in zip(tr, tr[1:]):
            moved = [f for f in a if f in names and a[f] != b[f]]
            assert len(moved) == 1, moved          # a Morris step moves one factor
            if moved[0] == factor:
                out.append((a, b))
    return out


def _resamples(rows, k, i):
    """Sobol: per base sample the rows A and AB_i (A with factor i taken from B)."""
    return [(rows[j * (k + 2)], rows[j * (k + 2) + 1 + i]) for j in range(len(rows) // (k + 2))]


def _flip_share(pairs):
    return sum(a["stable"] != b["stable"] for a, b in pairs) / len(pairs)


@pytest.mark.skipif(not MORRIS_RESULTS.exists(), reason="the wide Morris screening has not been run")
def test_where_the_rankings_differ_the_designs_say_why():
    """The three sub-bullets of "Where the rankings differ", recomputed from the per-point
    results of both runs: the share of b's Morris steps and Sobol resamples that change `stable`,
    and where b acts; the same for the two-level τ = 0 reading against the disc stiffness; and
    where Gd's Morris changes and the points unstable at zero delay lie."""
    sp = load_spec(SPEC)
    k, names = len(sp.factors), [f.name for f in sp.factors]
    mrows, srows = csv_rows(MORRIS_RESULTS), _rows()
    assert len(mrows) % (k + 1) == 0 and len(srows) == sp.n * (k + 2)

    def morris(f):
        return _changes(mrows, names, f)

    def sobol(f):
        return _resamples(srows, k, names.index(f))
    # b: below 1 the delay margin is below the reflex limit ≥ 3× as often (Sobol's A and B rows)
    ab = [r for j in range(sp.n) for r in (srows[j * (k + 2)], srows[(j + 1) * (k + 2) - 1])]
    low = [r["verdict"] == "below_reflex_limit" for r in ab if float(r["b"]) < 1.0]
    high = [r["verdict"] == "below_reflex_limit" for r in ab if float(r["b"]) >= 1.0]
    assert np.mean(low) >= 3 * np.mean(high), (np.mean(low), np.mean(high))
    lo, hi = next(f.bounds for f in sp.factors if f.name == "b")
    assert (1.0 - lo) / (hi - lo) == pytest.approx(1 / 7)        # "the lowest seventh"
    # the Morris grid: a quarter of its points on b = 0.5, each b step two thirds of the range
    mb = [float(r["b"]) for r in mrows]
    assert 0.2 < mb.count(lo) / len(mb) < 0.3
    assert all(abs(abs(float(x["b"]) - float(y["b"])) - 2 / 3 * (hi - lo)) < 1e-9
               for x, y in morris("b"))
    assert _flip_share(morris("b")) > _flip_share(sobol("b"))
    # the τ = 0 reading: more changes than the disc stiffness per Morris step, fewer per Sobol
    # resample; it keeps its level in about half the resamples (binomial, 3 σ)
    tz, ds = "readings.stability_at_zero_delay", "disc_stiffness_scale"
    assert _flip_share(morris(tz)) > _flip_share(morris(ds))
    assert _flip_share(sobol(tz)) < _flip_share(sobol(ds))
    kept = sum(a[tz] == b[tz] for a, b in sobol(tz))
    assert abs(kept - sp.n / 2) <= 3 * math.sqrt(sp.n / 4), kept
    assert all(a[tz] != b[tz] for a, b in morris(tz))
    # Gd: half of its Morris changes make the spine unstable at zero delay, at Gp = 0; most of
    # the Morris points unstable at zero delay have Gp = 0; the Sobol run has a smaller share of
    # them and a smaller share of Gd resamples that change the verdict
    gd = [(a, b) for a, b in morris("Gd") if a["stable"] != b["stable"]]
    to_unstable = [(a, b) for a, b in gd if "unstable_at_zero_delay" in (a["verdict"], b["verdict"])]
    assert 2 * len(to_unstable) >= len(gd) and all(float(a["Gp"]) == 0.0 for a, _ in to_unstable)
    mu = [r for r in mrows if r["verdict"] == "unstable_at_zero_delay"]
    su = [r for r in srows if r["verdict"] == "unstable_at_zero_delay"]
    assert 2 * sum(float(r["Gp"]) == 0.0 for r in mu) > len(mu)
    assert len(su) / len(srows) < len(mu) / len(mrows)
    assert _flip_share(sobol("Gd")) < _flip_share(morris("Gd"))

STARTS = ROOT / "docs" / f"sensitivity_{NAME}_starts.csv"


@pytest.mark.skipif(not STARTS.exists(), reason="the per-start record has not been written")
def test_where_a_scenarios_time_goes_by_hand():
    """The per-start file is the design's distinct scenarios (each at its first design point,
    as the results file has them), with at most n_starts starts each, a start for every scenario
    with an optimum, start times within the scenario's wall time and SLSQP's exit statuses; the
    paragraph's shares, counts, median and tail are recomputed from it here."""
    sp, rows = load_spec(SPEC), _rows()
    st = csv_rows(STARTS)
    first = {}
    for r in rows:
        first.setdefault(tuple(r[f.name] for f in sp.factors), r)
    by = {}
    for r in st:
        by.setdefault(int(r["point"]), []).append(r)
    assert set(by) == {int(r["point"]) for r in first.values()}
    for i, rs in by.items():
        assert len({r["elapsed_s"] for r in rs}) == 1, i
        real = [r for r in rs if r["start"] != ""]
        assert len(real) == len(rs) or len(rs) == 1, i           # no start: one row
        assert sorted(int(r["start"]) for r in real) == list(range(len(real))), i
        assert len(real) <= sp.base["n_starts"] + len(RESCUE_TIGHTENING)   # seeded + rescue
        # a start's time is part of its scenario's (the file rounds both to 0.1 ms)
        assert sum(float(r["time_s"]) for r in real) <= float(rs[0]["elapsed_s"]) + 5e-4 * (
            len(real) + 1), i
        if math.isfinite(num(rows[i]["power_W"])):
            assert real, i
    real = [r for r in st if r["start"] != ""]
    assert {r["method"] for r in real} == {"SLSQP"}
    assert {int(r["exit_status"]) for r in real} <= {0, 3, 4, 5, 6, 7, 8, 9}
    t = np.array([float(r["time_s"]) for r in real])
    ex = np.array([int(r["exit_status"]) for r in real])
    it = np.array([int(r["iterations"]) for r in real])
    wall = sum(float(rs[0]["elapsed_s"]) for rs in by.values())
    line = next(ln for ln in _region().splitlines() if ln.startswith("**Where a scenario's time"))
    assert f"design's {len(by)} distinct scenarios" in line
    assert f"take {100 * t.sum() / wall:.0f} % of the scenarios' wall time" in line
    conv = ex == 0
    assert f"{100 * t[conv].sum() / t.sum():.0f} % is in the {conv.sum()} starts that converged" in line
    assert f"{100 * t[ex == 8].sum() / t.sum():.0f} % in the {(ex == 8).sum()} that ended on a failed" in line
    assert f"{100 * t[ex == 9].sum() / t.sum():.1f} % in the {(ex == 9).sum()} that reached" in line
    rest = ~np.isin(ex, [0, 8, 9])
    assert f"{100 * t[rest].sum() / t.sum():.2f} % in the {rest.sum()} others" in line
    assert f"a median of {np.median(it[conv]):.0f} iterations" in line
    per = np.median(t[conv] / np.maximum(it[conv], 1))
    assert f"({1e3 * per:.1f} ms each, wall)" in line
    assert "the iteration limit (exit 9, fmincon's MaxIterations 1000)" in line
    assert FMINCON_DEFAULTS["MaxIterations"] == 1000 and (it[ex == 9] >= 1000).all()
    # the tail: the converged starts at or above the 90th percentile of their iterations (the
    # smallest count that at least 10 % of them reach), by hand
    srt = np.sort(it[conv])
    k = srt[int(math.ceil(0.9 * (len(srt) - 1)))]
    tail = conv & (it >= k)
    share = t[tail].sum() / t[conv].sum()
    assert f"those of {k} iterations or more ({100 * tail.sum() / conv.sum():.0f} % of them) take " \
        f"{100 * share:.0f} % of the converged starts' time" in line
    # the conclusion: the slow converged starts carry more of the time than all failing ones
    assert t[tail].sum() > t[~conv].sum() and share > 0.3
    # one start instead of all: where start 0 alone reaches the best feasible power (to
    # SAME_OPTIMUM_REL), and the cost with start 0's time only; far from the target's cut
    hit = n_opt = 0
    for rs in by.values():
        own = [r for r in rs if r["start"] != ""]
        feas = [float(r["power_W"]) for r in own if r["feasible"] == "1"]
        if feas:
            n_opt += 1
            r0 = next(r for r in own if r["start"] == "0")
            hit += r0["feasible"] == "1" and abs(float(r0["power_W"]) - min(feas)) <= \
                SAME_OPTIMUM_REL * min(feas)
    t0 = sum(float(r["time_s"]) for r in real if r["start"] == "0")
    cheaper = wall / (wall - t.sum() + t0)
    assert f"at {100 * hit / n_opt:.0f} % of the {n_opt} scenarios with a feasible start" in line
    assert f"would cost {cheaper:.1f}× less" in line
    run = json.loads(RUN.read_text(encoding="utf-8"))
    need = TARGET_S * WORKERS / (TARGET_N * (2 * len(sp.factors) + 2))
    assert cheaper < run["rows_mean_cpu_s"] / need and hit < n_opt   # the last finding's words

PROBE = ROOT / "docs" / "sensitivity_wide_sobol_cost_probe.json"


@pytest.mark.skipif(not PROBE.exists(), reason="the cost probe has not been run")
def test_the_cost_findings_read_the_records():
    """The last bullet and the generated cost paragraph: the Sobol design costs more CPU per
    scenario than the Morris run recorded for its own; today's code at today's load costs more on
    every re-timed Morris point; the SQP's saving on the Sobol base sample is below the cut the
    target needs; the paragraph's numbers are the probe record's."""
    s = json.loads(RUN.read_text(encoding="utf-8"))
    m = json.loads((ROOT / "docs" / "sensitivity_wide_morris_1000_run.json").read_text(
        encoding="utf-8"))
    c = json.loads(PROBE.read_text(encoding="utf-8"))
    assert s["rows_mean_cpu_s"] > m["cpu_s_total"] / m["distinct_points"]
    assert all(p["cpu_s_now"] > p["cpu_s_then"] for p in c["morris_points"])
    assert all(p["verdict_now"] == p["verdict_then"] for p in c["morris_points"])
    a = sum(p["slsqp"]["cpu_s"] for p in c["sobol_points"])
    b = sum(p["sqp"]["cpu_s"] for p in c["sobol_points"])
    need = TARGET_S * WORKERS / (TARGET_N * (2 * len(load_spec(SPEC).factors) + 2))
    assert a / b < s["rows_mean_cpu_s"] / need
    text = _region()
    line = next(ln for ln in text.splitlines() if ln.startswith("**What the cost per scenario"))
    now = sum(p["cpu_s_now"] for p in c["morris_points"])
    then = sum(p["cpu_s_then"] for p in c["morris_points"])
    assert f"took {now:.1f} s of CPU against the {then:.1f} s" in line
    assert f"{b:.1f} s against {a:.1f} s of CPU ({a / b:.2f}× in all" in line


@pytest.mark.skipif(not PROBE.exists(), reason="the cost probe has not been run")
def test_what_one_scenario_is_made_of_reads_the_probe():
    """The paragraph on the eigen-decompositions per scenario: its counts, shares and the floor
    against the target's per-scenario budget, recomputed from the probe record's raw counts; the
    floor is the smaller solver's count × the time of one decomposition alone."""
    c = json.loads(PROBE.read_text(encoding="utf-8"))
    m = c["made_of"]
    n, t = m["scenarios"], m["eig_alone_s"]
    assert n == len(c["sobol_points"]) == len(load_spec(SPEC).factors) + 2
    line = next(ln for ln in _region().splitlines() if ln.startswith("**What one scenario is made"))
    for s, inner in (("slsqp", "calls of SLSQP's compiled core"), ("sqp", "QP solves")):
        r = m[s]
        e, i = r["eig"]["calls"] / n, r["inner"]["calls"] / n
        pe = 100 * r["eig"]["cpu_s"] / r["total_cpu_s"]
        assert f"{e:.0f} eigen-solver calls" in line and f"{i:.0f} {inner}" in line, s
        assert f"{e:.0f} eigen-solver calls per scenario ({pe:.0f} %" in line or \
            f"{e:.0f} eigen-solver calls ({pe:.0f} %)" in line, s
        # a profile's inner solves are part of the scenario's time, the counts are whole calls
        assert 0 < r["inner"]["cpu_s"] + r["eig"]["cpu_s"] <= r["total_cpu_s"], s
    floor = min(m["slsqp"]["eig"]["calls"], m["sqp"]["eig"]["calls"]) / n * t
    need = TARGET_S * WORKERS / (TARGET_N * (2 * len(load_spec(SPEC).factors) + 2))
    assert f"{t * 1e6:.0f} µs" in line and f"costs {floor:.2f} s per scenario" in line
    assert f"{floor / need:.1f}× the {need:.3f} s the target allows" in line
    # the claim "whatever the optimiser": the decompositions alone exceed the budget
    assert floor > need


def test_the_printed_digits_tolerance_has_a_near_miss():
    """A printed 3-significant-digit value is within REL of the value, not beyond: 0.571 prints
    0.5712 and 0.5705, not 0.5745 (0.6 % off)."""
    assert _close("0.571", 0.5712) and _close("0.571", 0.5705)
    assert not _close("0.571", 0.5745) and not _close("0.571", 0.571 * (1 + 2 * REL))


@pytest.mark.skipif(not MORRIS_RESULTS.exists(), reason="the wide Morris screening has not been run")
def test_morris_on_the_percentile_of_tau_m_puts_gp_and_b_first():
    """The percentile finding's last sentence: τm's percentile within the Morris design (ranked
    by hand as in test_the_percentile_of_tau_m_by_hand), its mean absolute change per step of
    each factor over the steps where both ends have a τm (every step is the same fraction of a
    range, so this orders the factors as μ* does), puts Gp and b first."""
    names = [f.name for f in load_spec(SPEC).factors]
    mrows = csv_rows(MORRIS_RESULTS)
    t = np.array([num(r["tau_m_s"]) for r in mrows])
    _, _, p = _ranks_by_hand(t)
    idx = {id(r): i for i, r in enumerate(mrows)}
    mu = {}
    for f in names:
        d = [abs(p[idx[id(b)]] - p[idx[id(a)]]) for a, b in _changes(mrows, names, f)]
        d = [x for x in d if math.isfinite(x)]
        mu[f] = float(np.mean(d))
    assert sorted(mu, key=lambda f: -mu[f])[:2] == ["Gp", "b"], mu
