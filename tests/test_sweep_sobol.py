"""The Sobol path of the sweeps (issue 28; spine_ref/studies/sweep.py, sweep_analysis.py): closed
forms through the same design, store and analysis as the real sweeps — an additive model with a
categorical factor (exact S1 = ST from the factors' variances, the categorical one a discrete
uniform variable), Ishigami's second-order index, and :func:`sobol_partial` (the indices where an
output is non-finite at some points) against SALib where every point is finite and against the
closed form where points are missing at random —; the spec's errors (one line naming the file
and the key); and a tiny real sweep through ``spine-ref sweep`` (plumbing and resume)."""
from __future__ import annotations

import csv
import json
import math
import sys

import cloudpickle
import numpy as np
import pytest

from spine_ref.base.errors import SpineRefInputError
from spine_ref.studies.executor import SerialExecutor
from spine_ref.studies.sweep import (Evaluator, SweepRun, analyse, complete_prefix, design_matrix,
                                     load_spec, point_definition, run_from_store, run_sweep,
                                     sobol_prefix, write_outputs)
from spine_ref.studies.sweep_analysis import sobol_partial
from spine_ref.studies.sweepstore import SQLiteStore

cloudpickle.register_pickle_by_value(sys.modules[__name__])

#: the categorical factor's level values in the additive model
G = {"a": 0.0, "b": 1.0, "c": 3.0}
#: |estimate − closed form| ≤ BAND × the bootstrap 95 % half-width: the closed form inside the
#: estimate's own 95 % interval (seeded, so the outcome is fixed; the bootstrap of a scrambled
#: Sobol' design overstates its error, which is why 1 is not too tight)
BAND = 1.0


def additive(d):
    """y = 2·x1 − x2 + g(c): the store row of the additive model."""
    y = 2.0 * d["x1"] - d["x2"] + G[d["c"]]
    return {"status": "ok", "verdict": "ok", "scalars": {"y": y}, "result": {}}


def ishigami(d):
    a, b = 7.0, 0.1
    y = (math.sin(d["x1"]) + a * math.sin(d["x2"]) ** 2
         + b * d["x3"] ** 4 * math.sin(d["x1"]))
    return {"status": "ok", "verdict": "ok", "scalars": {"y": y}, "result": {}}


def _run(spec, fn, name):
    return run_sweep(spec, SQLiteStore(":memory:"), SerialExecutor(),
                     evaluator=Evaluator(name, fn), progress=lambda m: None)


def _direct(spec, fn):
    """The SweepRun of ``spec`` with ``fn`` evaluated in this process at each design point's
    definition (the sweep's design_matrix and point_definition), without the store: thousands
    of points in milliseconds, for the closed forms (the store and executor are the
    run_sweep tests' and the tiny real sweep's)."""
    sp = load_spec(spec)
    X = design_matrix(sp)
    keys = [str(i) for i in range(len(X))]
    rows = {k: {**fn(point_definition(sp, u))["scalars"],
                "definition_json": json.dumps(point_definition(sp, u))}
            for k, u in zip(keys, X)}
    return SweepRun(spec=sp, X=X, keys=keys, rows=rows, computed=len(X), reused=0, wall_s=0.0,
                    complete=True)


def _additive_closed_form(c1=2.0, c2=-1.0):
    """Variances of the parts: c1·x1, x1 ~ U(0, 1): c1²/12; c2·x2, x2 ~ U(−1, 3): c2²·16/12;
    g(c), c uniform over its 3 levels: E g² − (E g)². Additive: S1 = ST = part / total."""
    g = np.array(list(G.values()))
    parts = np.array([c1 ** 2 / 12, c2 ** 2 * 16 / 12, np.mean(g ** 2) - np.mean(g) ** 2])
    return parts / parts.sum()


def test_additive_model_with_a_categorical_factor_has_its_closed_form_indices(tmp_path):
    spec = {"name": "additive", "outputs": ["y"],
            "design": {"method": "sobol", "n": 256, "seed": 5},
            "factors": {"x1": [0.0, 1.0], "x2": [-1.0, 3.0], "c": {"levels": list(G)}}}
    run = _direct(spec, additive)
    # closed form: 1/3, 4/3, 14/9 of 29/9
    exact = _additive_closed_form()
    np.testing.assert_allclose(exact, [3 / 29, 12 / 29, 14 / 29], rtol=1e-14)
    # the categorical factor is a discrete uniform variable: each level 1/3 of the design
    # (a scrambled Sobol' sequence balances each third of [0, 3) to within a few points)
    levels = [run.rows[k]["definition_json"] for k in run.keys]
    counts = {c: sum(f'"c": "{c}"' in d for d in levels) for c in G}
    assert all(abs(n / len(levels) - 1 / 3) < 0.03 for n in counts.values()), counts
    r = analyse(run, num_resamples=300)["y"]
    for key in ("S1", "ST"):
        assert np.all(np.abs(r[key] - exact) <= BAND * r[f"{key}_conf"]), (key, r[key], exact)
    # near miss: the closed form of a neighbouring model (x2's coefficient −1.5 instead of −1)
    # lies outside the band, so the band tells the two models apart
    wrong = _additive_closed_form(c2=-1.5)
    assert np.any(np.abs(r["ST"] - wrong) > BAND * r["ST_conf"]), (r["ST"], wrong)
    out = write_outputs(run, tmp_path / "out")
    with open(out / "indices.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [r_["factor"] for r_ in rows] == ["x1", "x2", "c"]
    assert {"S1", "S1_conf", "ST", "ST_conf", "n_base"} <= set(rows[0])
    assert (out / "indices.png").exists()


def test_second_order_index_of_ishigami(tmp_path):
    """Ishigami (a = 7, b = 0.1; Sobol' & Levitan 1999): the only interaction is x1·x3, S13 =
    V13/V with V13 = b²π⁸·8/225; S12 = S23 = 0. N = 1024 (8 192 points): at N = 256 the
    interval of S13 still contains 0."""
    a, b, pi = 7.0, 0.1, math.pi
    V1, V2, V13 = 0.5 * (1 + b * pi ** 4 / 5) ** 2, a ** 2 / 8, b ** 2 * pi ** 8 * 8 / 225
    S13 = V13 / (V1 + V2 + V13)
    spec = {"name": "ish2", "outputs": ["y"],
            "design": {"method": "sobol", "n": 1024, "seed": 3, "calc_second_order": True},
            "factors": {f"x{i}": [-pi, pi] for i in (1, 2, 3)}}
    sp = load_spec(spec)
    assert sp.n_points == 1024 * (2 * 3 + 2) == len(design_matrix(sp))
    run = _direct(spec, ishigami)
    r = analyse(run, num_resamples=300)["y"]
    S2, C2 = r["S2"], r["S2_conf"]
    for (i, j), exact in {(0, 2): S13, (0, 1): 0.0, (1, 2): 0.0}.items():
        assert abs(S2[i, j] - exact) <= BAND * C2[i, j], ((i, j), S2[i, j], exact, C2[i, j])
    # near miss: S13 is told apart from 0 (the interaction is found)
    assert abs(S2[0, 2]) > BAND * C2[0, 2]
    out = write_outputs(run, tmp_path / "out", plots=False)
    with open(out / "indices_second_order.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [(x["factor_i"], x["factor_j"]) for x in rows] == [("x1", "x2"), ("x1", "x3"),
                                                              ("x2", "x3")]
    assert float(rows[1]["S2"]) == pytest.approx(S2[0, 2], rel=1e-12)


def _ishigami_Y(n, seed):
    from SALib.sample import sobol as sample
    pr = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3}
    X = sample.sample(pr, n, calc_second_order=False, seed=seed)
    Y = np.sin(X[:, 0]) + 7.0 * np.sin(X[:, 1]) ** 2 + 0.1 * X[:, 2] ** 4 * np.sin(X[:, 0])
    return pr, Y


def test_sobol_partial_equals_salib_when_every_point_is_finite():
    from SALib.analyze import sobol
    pr, Y = _ishigami_Y(128, 4)
    ref = sobol.analyze(pr, Y, calc_second_order=False, num_resamples=200, seed=7)
    got = sobol_partial(pr, Y, num_resamples=200, seed=7)
    # the same estimators, normalisation and resamples: equal to round-off (≈ 1e-16 relative
    # per operation over 128-term means)
    for key in ("S1", "S1_conf", "ST", "ST_conf"):
        np.testing.assert_allclose(got[key], ref[key], rtol=1e-12, atol=1e-14)
    assert got["n_base"] == [128] * 3
    # near miss: one output changed by 1e-6 relative moves the estimate beyond that tolerance
    Y2 = Y.copy()
    Y2[5] *= 1 + 1e-6
    moved = sobol_partial(pr, Y2, num_resamples=200, seed=7)
    assert np.max(np.abs(moved["S1"] - ref["S1"]) / np.abs(ref["S1"]).max()) > 1e-12


def test_sobol_partial_with_points_missing_at_random_keeps_the_closed_form():
    """Points made non-finite at random (independently of the inputs, 10 %): per factor the base
    samples with A, B and AB_i finite remain (≈ 0.9³ of them, no longer a balanced Sobol' set:
    N = 1024 for intervals of ≈ 0.1), and their indices are Ishigami's closed form within the
    band; the closed form without the x1·x3 interaction (ST = S1) is outside it."""
    a, b, pi = 7.0, 0.1, math.pi
    V1, V2, V13 = 0.5 * (1 + b * pi ** 4 / 5) ** 2, a ** 2 / 8, b ** 2 * pi ** 8 * 8 / 225
    V = V1 + V2 + V13
    S1, ST = np.array([V1, V2, 0.0]) / V, np.array([V1 + V13, V2, V13]) / V
    pr, Y = _ishigami_Y(1024, 11)
    rng = np.random.default_rng(0)
    Y[rng.random(Y.size) < 0.1] = np.nan
    r = sobol_partial(pr, Y, num_resamples=300, seed=3)
    fin = np.isfinite(Y).reshape(-1, 5)
    assert r["n_base"] == [int((fin[:, 0] & fin[:, 4] & fin[:, i + 1]).sum()) for i in range(3)]
    assert all(600 < n < 850 for n in r["n_base"])
    assert np.all(np.abs(r["S1"] - S1) <= BAND * r["S1_conf"]), (r["S1"], S1, r["S1_conf"])
    assert np.all(np.abs(r["ST"] - ST) <= BAND * r["ST_conf"]), (r["ST"], ST, r["ST_conf"])
    # near miss: no interaction (ST = S1) is told apart for x1 and x3
    assert np.all((np.abs(r["ST"] - S1) > BAND * r["ST_conf"])[[0, 2]]), (r["ST"], S1)


def test_analyse_says_how_a_partly_nonfinite_output_was_used():
    spec = {"name": "ishn", "outputs": ["y"], "design": {"method": "sobol", "n": 32, "seed": 2},
            "factors": {f"x{i}": [-math.pi, math.pi] for i in (1, 2, 3)}}
    run = _direct(spec, ishigami)
    k0 = run.keys[1]                       # the AB_1 row of base sample 0
    run.rows[k0] = {**run.rows[k0], "y": None}
    r = analyse(run, num_resamples=50)["y"]
    assert r["n_base"] == [31, 32, 32]
    assert "1 of 160 points have a non-finite y" in r["note"] and "31–32 of 32" in r["note"]


@pytest.mark.parametrize("design, key, words", [
    ('method = "sobol"\nn = 48\n', "design.n", "power of 2.*got 48 .e\\.g\\. 32 or 64"),
    ('method = "sobol"\nn = 32\ncalc_second_order = "yes"\n', "design.calc_second_order",
     "true or false"),
    ('method = "morris"\nn = 4\ncalc_second_order = true\n', "design.calc_second_order",
     "Sobol design"),
    ('method = "sobol"\nn = 32\nsecond_order = true\n', "design", "unknown keys"),
])
def test_sobol_spec_errors_name_the_file_and_key(tmp_path, design, key, words):
    p = tmp_path / "s.toml"
    p.write_text(f'name = "s"\n[design]\n{design}[factors]\nq = [15.0, 25.0]\n',
                 encoding="utf-8")
    with pytest.raises(SpineRefInputError, match=rf"s\.toml.*{key}") as ei:
        load_spec(p)
    import re
    assert re.search(words, str(ei.value)), str(ei.value)
    assert "\n" not in str(ei.value)


def test_sobol_design_line_says_second_order_and_the_default():
    sp = load_spec({"design": {"method": "sobol", "n": 4},
                    "factors": {"q": [1.0, 2.0], "b": [1.0, 2.0]}})
    line = sp.describe(sp.n_points)
    assert "calc_second_order = false (default)" in line and "→ 16 design points" in line
    sp = load_spec({"design": {"method": "sobol", "n": 4, "calc_second_order": True},
                    "factors": {"q": [1.0, 2.0], "b": [1.0, 2.0]}})
    assert sp.describe(sp.n_points).endswith("→ 24 design points")   # 4 × (2·2 + 2)
    assert len(design_matrix(sp)) == 24


def test_a_tiny_real_sobol_sweep_through_the_command(tmp_path, capsys):
    """``spine-ref sweep`` on a Sobol spec of real scenarios (q around the thesis's 20, 2 base
    samples × 3 rows; with one factor AB_1 is B, so 4 distinct scenarios, one start each): the
    indices and results are written, and a second run computes nothing (every point from the
    store)."""
    from spine_ref.cli import main
    spec = tmp_path / "tiny_sobol.toml"
    spec.write_text('name = "tiny_sobol"\noutputs = ["power_W", "stable"]\n'
                    '[base]\nsimulate = false\nspread = false\nn_starts = 1\n'
                    '[design]\nmethod = "sobol"\nn = 2\nseed = 1\n'
                    '[factors]\nq = [15.0, 25.0]\n', encoding="utf-8")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--serial", "--out", str(out), "--no-plots"]) == 0
    first = capsys.readouterr().out
    assert "4 points, 4 computed, 0 from the store" in first, first
    with open(out / "tiny_sobol" / "indices.csv", newline="", encoding="utf-8") as fh:
        rows = {r["output"]: r for r in csv.DictReader(fh)}
    assert set(rows) == {"power_W", "stable"} and rows["power_W"]["n_base"] == "2"
    assert math.isfinite(float(rows["power_W"]["ST"]))
    with open(out / "tiny_sobol" / "results.csv", newline="", encoding="utf-8") as fh:
        assert len(list(csv.DictReader(fh))) == 4
    assert main(["sweep", str(spec), "--serial", "--out", str(out), "--no-plots"]) == 0
    assert "4 points, 0 computed, 4 from the store" in capsys.readouterr().out
    # the same design with n = 4: its first 2 base samples are that store's; --analyse-only
    # refuses the whole design (naming the prefix), --prefix largest analyses the first 2
    # (the same indices as the n = 2 run, under out/<name>.n2), computing nothing
    big = tmp_path / "tiny_sobol4.toml"
    big.write_text(spec.read_text(encoding="utf-8").replace('name = "tiny_sobol"',
                                                            'name = "tiny_sobol4"')
                   .replace("n = 2", "n = 4"), encoding="utf-8")
    store = str(out / "tiny_sobol.sqlite")
    code = main(["sweep", str(big), "--analyse-only", "--store", store, "--out", str(out),
                 "--no-plots"])
    assert code == 2 and "--prefix 2" in capsys.readouterr().err
    assert main(["sweep", str(big), "--analyse-only", "--prefix", "largest", "--store", store,
                 "--out", str(out), "--no-plots"]) == 0
    assert "none computed" in capsys.readouterr().out
    with open(out / "tiny_sobol4.n2" / "indices.csv", newline="", encoding="utf-8") as fh:
        again = {r["output"]: r for r in csv.DictReader(fh)}
    assert {o: (r["S1"], r["ST"]) for o, r in again.items()} == {
        o: (r["S1"], r["ST"]) for o, r in rows.items()}
    assert main(["sweep", str(big), "--prefix", "2", "--store", store]) == 2
    assert "give --analyse-only too" in capsys.readouterr().err


ISHIGAMI_8 = {"name": "ish8", "outputs": ["y"], "design": {"method": "sobol", "n": 8, "seed": 5},
              "factors": {f"x{i}": [-math.pi, math.pi] for i in (1, 2, 3)}}


def test_a_sobol_prefix_is_the_smaller_design_and_refuses_a_wrong_n():
    """sobol_prefix(spec, n): the design of n, point for point the first n·(k + 2) rows of the
    larger one (also with second order, n·(2k + 2)), named <name>.n<n>; n must be a power of 2
    from 2 to design.n: 2 and 8 are, 1, 6 and 16 are not; a Morris spec has no prefix."""
    X = design_matrix(load_spec(ISHIGAMI_8))
    for n in (2, 4, 8):
        sub = sobol_prefix(ISHIGAMI_8, n)
        assert sub.n == n and sub.name == f"ish8.n{n}"
        assert np.array_equal(design_matrix(sub), X[:n * 5])
        assert np.array_equal(design_matrix(sub), design_matrix(load_spec({**ISHIGAMI_8, "design": {
            **ISHIGAMI_8["design"], "n": n}})))
    two = {**ISHIGAMI_8, "design": {**ISHIGAMI_8["design"], "calc_second_order": True}}
    assert np.array_equal(design_matrix(sobol_prefix(two, 4)),
                          design_matrix(load_spec(two))[:4 * 8])
    for n in (1, 6, 16):
        with pytest.raises(SpineRefInputError, match="power of 2 from 2 to design.n = 8"):
            sobol_prefix(ISHIGAMI_8, n)
    morris = {**ISHIGAMI_8, "design": {"method": "morris", "n": 4, "seed": 1}}
    with pytest.raises(SpineRefInputError, match="needs a Sobol design, not 'morris'"):
        sobol_prefix(morris, 2)


def test_a_stored_prefix_is_analysed_like_its_own_run(tmp_path):
    """A store holding only the first 4 base samples of the n = 8 design: complete_prefix says
    4 (not 8, nor 2); the whole design is refused with how many points are missing and the
    prefix to use; the prefix from the store is the run of the n = 4 design, indices equal; a
    missing store is one line naming it (and is not created)."""
    ev = Evaluator("ishigami", ishigami)
    store = tmp_path / "s.sqlite"
    four = {**ISHIGAMI_8, "design": {**ISHIGAMI_8["design"], "n": 4}}
    direct = run_sweep(four, SQLiteStore(store), SerialExecutor(), evaluator=ev,
                       progress=lambda m: None)
    assert complete_prefix(ISHIGAMI_8, store, evaluator=ev) == 4
    with pytest.raises(SpineRefInputError, match=r"20 of the 40 design points of ish8 are not in "
                                                 r"the store .*--prefix 4"):
        run_from_store(ISHIGAMI_8, store, evaluator=ev)
    got = run_from_store(sobol_prefix(ISHIGAMI_8, 4), store, evaluator=ev)
    assert got.keys == direct.keys and got.computed == 0 and got.complete
    # the same through prefix= (a number, or the largest complete one from one match)
    for pre in (4, "largest"):
        by = run_from_store(ISHIGAMI_8, store, evaluator=ev, prefix=pre)
        assert by.spec.name == "ish8.n4" and by.keys == direct.keys, pre
        assert np.array_equal(by.X, got.X), pre
    a, b = analyse(got, num_resamples=100)["y"], analyse(direct, num_resamples=100)["y"]
    assert np.array_equal(a["ST"], b["ST"]) and np.array_equal(a["S1"], b["S1"])
    # another evaluator's rows do not count
    with pytest.raises(SpineRefInputError, match="holds no rows of the evaluator other"):
        complete_prefix(ISHIGAMI_8, store, evaluator=Evaluator("other", ishigami))
    two = {**ISHIGAMI_8, "design": {**ISHIGAMI_8["design"], "seed": 6}}   # none of it stored
    with pytest.raises(SpineRefInputError, match="not even the first 2 base samples of ish8"):
        run_from_store(two, store, evaluator=ev, prefix="largest")
    missing = tmp_path / "none.sqlite"
    with pytest.raises(SpineRefInputError, match="none.sqlite': no such results store"):
        run_from_store(ISHIGAMI_8, missing, evaluator=ev)
    assert not missing.exists()


def test_the_convergence_of_a_sobol_design_is_its_prefixes_analyses(tmp_path):
    """sobol_convergence: on Ishigami at n = 64 the prefixes N' = 16, 32, 64; each N' entry is the
    analysis of the design of N' itself (its own run, same seed), the full one the design's
    analysis; write_outputs writes them to indices_convergence.csv; a design of n = 16 (below
    2 × 16) has none, one of n = 32 has N' = 16 and 32."""
    from spine_ref.studies.sweep_analysis import sobol_convergence
    spec = {"name": "ish64", "outputs": ["y"], "design": {"method": "sobol", "n": 64, "seed": 4},
            "factors": {f"x{i}": [-math.pi, math.pi] for i in (1, 2, 3)}}
    run = _direct(spec, ishigami)
    conv = sobol_convergence(run, num_resamples=200)
    assert sorted(conv["y"]) == [16, 32, 64]
    for m in (16, 32):
        small = _direct({**spec, "design": {**spec["design"], "n": m}}, ishigami)
        r = analyse(small, num_resamples=200)["y"]
        np.testing.assert_allclose(conv["y"][m][0], r["ST"], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(conv["y"][m][1], r["ST_conf"], rtol=1e-12, atol=1e-15)
    r = analyse(run, num_resamples=200)["y"]
    np.testing.assert_allclose(conv["y"][64][0], r["ST"], rtol=1e-12, atol=1e-15)
    write_outputs(run, tmp_path / "o", plots=False)
    with open(tmp_path / "o" / "indices_convergence.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * 3 and {r["base_samples"] for r in rows} == {"16", "32", "64"}
    assert sobol_convergence(_direct({**spec, "design": {**spec["design"], "n": 16}},
                                     ishigami)) == {}
    assert sorted(sobol_convergence(_direct({**spec, "design": {**spec["design"], "n": 32}},
                                            ishigami), num_resamples=50)["y"]) == [16, 32]
