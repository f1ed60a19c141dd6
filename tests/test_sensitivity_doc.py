"""The generated region of the wide screening in docs/sensitivity.md says what its run found
(issue 20): the per-point results the run wrote (docs/sensitivity_wide_morris_1000_results.csv)
are the design of tools/sweeps/wide_morris_1000.toml, and the verdict counts, stability classes,
stable fractions per factor value and the Morris μ* of the 0/1 outputs in the text are recomputed
here from that file — counted and differenced by hand, not by the tool's or SALib's code — and
the index tables equal the committed indices file."""
from __future__ import annotations

import csv
import math
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from doc_tables import csv_rows, generated_region, num, printed_close, table_after
from spine_ref.studies.sweep import design_matrix, load_spec

ROOT = Path(__file__).resolve().parent.parent
NAME = "wide_morris_1000"
DOC = ROOT / "docs" / "sensitivity.md"
RESULTS = ROOT / "docs" / f"sensitivity_{NAME}_results.csv"
INDICES = ROOT / "docs" / f"sensitivity_{NAME}_indices.csv"
SPEC = ROOT / "tools" / "sweeps" / f"{NAME}.toml"
#: the text prints 3 significant digits (floatfmt ".3g"): a printed x is within half a unit of
#: its third digit, 5e-3 relative, of the value
REL = 5e-3
BINARY = ("stable", "stable_equilibrium", "equilibrium_feasible")

pytestmark = pytest.mark.skipif(not RESULTS.exists(), reason="the wide screening has not been run")


def _region():
    return generated_region(DOC, NAME)


def _rows():
    return csv_rows(RESULTS)


def _close(printed, value):
    return printed_close(printed, value, REL, 1e-12)


def test_results_file_is_the_design_of_the_spec():
    sp = load_spec(SPEC)
    X = design_matrix(sp)
    rows = _rows()
    assert len(rows) == len(X) == sp.n_points
    for r, u in zip(rows, X):
        for f, x in zip(sp.factors, u):
            v = f.value(float(x))
            assert (r[f.name] == v) if f.levels else float(r[f.name]) == pytest.approx(v, abs=1e-12)


def test_verdict_counts_and_stability_classes():
    rows, text = _rows(), _region()
    line = next(ln for ln in text.splitlines() if ln.startswith("Verdicts over the design: "))
    got = dict((k, int(v)) for k, v in re.findall(r"(\w+): (\d+)", line))
    assert got == dict(Counter(r["verdict"] for r in rows))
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
    line = line.split("Stability classes: ", 1)[1]
    printed = {k.strip(): int(v) for k, v in re.findall(r"([^:;]+): (\d+)", line)}
    for key, n in cls.items():
        assert [v for k, v in printed.items() if k.endswith(key)] == [n], (key, printed)
    assert sum(printed.values()) == len(rows)


def test_stable_fraction_per_factor_value():
    sp = load_spec(SPEC)
    rows, table = _rows(), table_after(_region(), "Fraction of the design points")
    assert len(table) == sum(len(f.levels) if f.levels else 4 for f in sp.factors)
    for t in table:
        f = next(x for x in sp.factors if x.name == t["factor"])
        at = [r for r in rows if (r[f.name] == t["value"] if f.levels
                                  else float(r[f.name]) == pytest.approx(float(t["value"]),
                                                                         rel=1e-3))]
        for o in BINARY:
            y = [num(r[o]) for r in at if not math.isnan(num(r[o]))]
            assert int(t[f"n ({o})"]) == len(y), (t, o)
            if y:   # printed with 3 decimals
                assert abs(float(t[f"{o} fraction"]) - sum(y) / len(y)) <= 5e-4 + 1e-12, (t, o)


def test_morris_mu_star_of_the_binary_outputs_by_hand():
    """Elementary effect of step j of a trajectory: (y_{j+1} − y_j)/Δ, Δ the step in units of
    the factor's range (SALib's Morris coordinates); μ* the mean of |effect| per factor (Morris
    1991). The 0/1 outputs are finite everywhere, so every step counts."""
    sp = load_spec(SPEC)
    X = design_matrix(sp)
    b = np.array(sp.problem["bounds"], dtype=float)
    U = (X - b[:, 0]) / (b[:, 1] - b[:, 0])
    rows, text = _rows(), _region()
    k = len(sp.factors)
    for o in BINARY:
        if o not in sp.outputs:
            continue
        y = np.array([num(r[o]) for r in rows])
        assert np.all(np.isfinite(y)), o
        ee = {i: [] for i in range(k)}
        for t in range(len(rows) // (k + 1)):
            for j in range(k):
                a, c = t * (k + 1) + j, t * (k + 1) + j + 1
                d = U[c] - U[a]
                i = int(np.argmax(np.abs(d)))
                ee[i].append((y[c] - y[a]) / d[i])
        mu_star = {sp.factors[i].name: float(np.mean(np.abs(v))) for i, v in ee.items()}
        table = table_after(text, f"**{o}**")
        assert {t["factor"] for t in table} == set(mu_star)
        for t in table:
            assert _close(t["μ*"], mu_star[t["factor"]]), (o, t, mu_star[t["factor"]])


def test_index_tables_equal_the_indices_file():
    sp = load_spec(SPEC)
    text = _region()
    with open(INDICES, newline="", encoding="utf-8") as fh:
        idx = list(csv.DictReader(fh))
    for o in sp.outputs:
        table = table_after(text, f"**{o}**")
        ref = {r["factor"]: r for r in idx if r["output"] == o}
        assert {t["factor"] for t in table} == set(ref), o
        for t in table:
            for col, key in (("μ*", "mu_star"), ("σ", "sigma"), ("μ", "mu")):
                assert _close(t[col], num(ref[t["factor"]][key])), (o, t["factor"], col)


def _indices():
    with open(INDICES, newline="", encoding="utf-8") as fh:
        out = {}
        for r in csv.DictReader(fh):
            out.setdefault(r["output"], {})[r["factor"]] = {k: num(r[k]) for k in
                                                           ("mu_star", "mu", "sigma")}
        return out


def _ranked(ix, output):
    d = ix[output]
    return sorted((f for f in d if not math.isnan(d[f]["mu_star"])),
                  key=lambda f: -d[f]["mu_star"])


def test_the_findings_read_the_indices():
    """The plain-words findings of docs/sensitivity.md ("What the wide screening says") against
    the run's indices: each claim below is one bullet's, so a rerun that changes the picture
    fails here instead of leaving the text contradicting its tables."""
    ix = _indices()
    eq, st, ok = ix["equilibrium_feasible"], ix["stable_equilibrium"], ix["stable"]
    # the equilibrium contains no stiffness, damping or reflex: those never change it
    for f in ("q", "b", "Gp", "Gd", "disc_stiffness_scale"):
        assert eq[f]["mu_star"] == 0.0, f
    assert eq["readings.load_anterior_m"]["mu"] > 0 and eq["load_N"]["mu"] < 0
    assert eq["readings.load_anterior_from"]["mu"] > 0 and eq["case"]["mu"] < 0
    # a stable equilibrium: q first (never against), then the τ = 0 count (never for); damping
    # never decides it; the position reflex helps
    assert _ranked(ix, "stable_equilibrium")[:2] == ["q", "readings.stability_at_zero_delay"]
    assert st["q"]["mu"] == pytest.approx(st["q"]["mu_star"])
    z = st["readings.stability_at_zero_delay"]
    assert z["mu"] == pytest.approx(-z["mu_star"])
    assert st["b"]["mu_star"] == 0.0 and st["Gd"]["mu_star"] == 0.0 and st["Gp"]["mu"] > 0
    # the verdict adds the delay margin: b and Gp among its top four, Gp against it
    assert {"b", "Gp"} <= set(_ranked(ix, "stable")[:4]) and ok["Gp"]["mu"] < 0
    # the deficit: q and the disc stiffness lead, both reduce it; σ > μ* everywhere it is defined
    de = ix["stability_deficit_1_s"]
    assert set(_ranked(ix, "stability_deficit_1_s")[:2]) == {"q", "disc_stiffness_scale"}
    for f in ("q", "disc_stiffness_scale"):
        assert de[f]["mu"] == pytest.approx(-de[f]["mu_star"])
    assert all(v["sigma"] > v["mu_star"] for v in de.values() if v["mu_star"] > 0)
    # power: the posture and the load first; then the disc stiffness and q, q with μ < 0
    top = _ranked(ix, "power_W")
    assert set(top[:4]) == {"case", "load_N", "readings.load_anterior_m",
                            "readings.load_anterior_from"}
    assert set(top[4:6]) == {"disc_stiffness_scale", "q"} and ix["power_W"]["q"]["mu"] < 0
    an = ix["power_W"]["readings.load_anterior_m"]
    assert an["sigma"] > an["mu_star"]
    # 1/τm: the τ = 0 count and the disc stiffness lead, σ far above μ*
    assert set(_ranked(ix, "inv_tau_m_1_s")[:2]) == {"readings.stability_at_zero_delay",
                                                     "disc_stiffness_scale"}
    assert all(ix["inv_tau_m_1_s"][f]["sigma"] > 2 * ix["inv_tau_m_1_s"][f]["mu_star"]
               for f in ("readings.stability_at_zero_delay", "disc_stiffness_scale"))


def test_the_findings_read_the_fractions():
    """The bullets' statements from the fraction table and the verdicts: unloaded points always
    have an equilibrium; at b = 0.5 the stable verdicts are far fewer than the stable equilibria
    (the reflex limit), at the other b values close to them; the disc stiffness's step from 0 to
    2/3 is the largest change of the stable-equilibrium fraction along the disc axis."""
    rows = _rows()

    def frac(o, f, v):
        y = [num(r[o]) for r in rows if float(r[f]) == pytest.approx(v)]
        y = [x for x in y if not math.isnan(x)]
        return sum(y) / len(y)
    assert frac("equilibrium_feasible", "load_N", 0.0) == 1.0
    ref = Counter(), Counter()
    for r in rows:   # the source-frame reference (0.072 m back) has the fewest equilibria
        ref[0][r["readings.load_anterior_from"]] += num(r["equilibrium_feasible"])
        ref[1][r["readings.load_anterior_from"]] += 1
    share = {k: ref[0][k] / ref[1][k] for k in ref[1]}
    assert min(share, key=share.get) == "source_frame"
    assert frac("stable", "b", 0.5) < 0.6 * frac("stable_equilibrium", "b", 0.5)
    for b in (5 / 3, 17 / 6, 4.0):
        assert frac("stable", "b", b) > 0.9 * frac("stable_equilibrium", "b", b), b
    d = [frac("stable_equilibrium", "disc_stiffness_scale", v) for v in (0, 2 / 3, 4 / 3, 2)]
    steps = np.abs(np.diff(d))
    assert steps[0] == steps.max() and d[1] > d[0]
    assert Counter(r["verdict"] for r in rows)["below_reflex_limit"] > 0


def test_timing_line_is_the_run_record():
    """The run's summary (docs/sensitivity_wide_morris_1000_run.json, written by the same run)
    against the text: points, wall time, workers, load, worker times per verdict; its verdict
    counts against the per-point file; and the record shows the issue's goal (1 000 scenarios in
    under 30 minutes on 2 local workers) as met or not — the text says which."""
    import json
    s = json.loads((ROOT / "docs" / f"sensitivity_{NAME}_run.json").read_text(encoding="utf-8"))
    text = _region()
    assert s["points"] == len(_rows()) == 1001 and s["computed_now"] + s["from_store"] == 1001
    assert s["verdicts"] == dict(Counter(r["verdict"] for r in _rows()))
    assert f"Wall time of the computing run: {s['wall_s']:.0f} s on {s['workers']} local" in text
    assert s["load"] in text
    for v, t in s["per_verdict_cpu_s"].items():
        assert f"{v} {t['median']:.2f} / {t['max']:.1f} (n = {t['n']})" in text, v
    assert s["workers"] == 2
    assert s["wall_s"] < 30 * 60, s["wall_s"]
