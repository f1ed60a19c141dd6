"""Sweeps (spine_ref/studies/sweep.py, executor.py, sweepstore.py; issue 10): a Dask sweep equals running
the scenarios one by one; a killed worker and an interrupted sweep resume with nothing computed
twice (rows and an evaluation log counted); the store key changes with every scenario field and
the code version; SALib's indices through the same machinery on functions with known indices
(Ishigami: closed-form Sobol indices; a linear function: exact Morris effects)."""
from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import fields, replace
from pathlib import Path

import cloudpickle
import numpy as np
import pytest

from spine_ref.base.errors import SpineRefInputError
from spine_ref.studies.executor import DaskExecutor, SerialExecutor
from spine_ref.model.readings import Readings
from spine_ref.pipeline.spine_main import Scenario, run_scenario
from spine_ref.studies.sweep import (Evaluator, analyse, canonical_scenario, evaluate_scenario, load_spec,
                             run_sweep, scenario_row, write_outputs)
from spine_ref.studies.sweepstore import SQLiteStore, code_version, export_rows, point_key

# the cheap evaluators below run on Dask workers, which cannot import this test module by name
cloudpickle.register_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def cluster():
    ex = DaskExecutor(n_workers=2)
    yield ex
    ex.close()


# ------------------------------------------------------------------------ cheap evaluators
def _log(d, what):
    with open(Path(d["log"]) / what, "a", encoding="utf-8") as fh:
        fh.write(f"{d['i']}\n")



def counted(d):
    """Evaluate x², logging each *finished* evaluation (one line per computation) in d["log"];
    the point with d["die"] set kills its worker the first time (before finishing)."""
    import time
    _log(d, "started")
    if d.get("die") and not (Path(d["log"]) / "died").exists():
        (Path(d["log"]) / "died").write_text("1")
        # dies mid-task, once the driver has stored every result finished so far (a result held
        # only by a dying worker, not yet fetched, would be recomputed: see executor.py)
        import sqlite3
        t0 = time.time()
        while time.time() - t0 < 60:
            with sqlite3.connect(d["store"]) as db:
                if db.execute("SELECT COUNT(*) FROM results").fetchone()[0] >= len(
                        _lines(d["log"], "finished")):
                    break
            time.sleep(0.1)
        time.sleep(0.5)
        os._exit(1)
    time.sleep(d.get("sleep", 0.0))
    _log(d, "finished")
    return {"status": "ok", "verdict": "ok", "scalars": {"y": d["x"] ** 2}, "result": {}}


def _lines(tmp, what):
    p = Path(tmp) / what
    return p.read_text().split() if p.exists() else []


def ishigami(d):
    """Ishigami function, a = 7, b = 0.1 (Ishigami & Homma 1990)."""
    x1, x2, x3 = d["x1"], d["x2"], d["x3"]
    y = math.sin(x1) + 7.0 * math.sin(x2) ** 2 + 0.1 * x3 ** 4 * math.sin(x1)
    return {"status": "ok", "verdict": "ok", "scalars": {"y": y}, "result": {}}


def linear(d):
    return {"status": "ok", "verdict": "ok", "result": {},
            "scalars": {"y": 3.0 * d["a"] - 2.0 * d["b"] + 0.5 * d["c"]}}


# ------------------------------------------------------------------------ store key
def test_key_changes_with_every_scenario_field_and_the_code_version():
    base = Scenario(simulate=False)
    d0 = canonical_scenario(base.to_dict())
    k0 = point_key(d0, "e", "v1")
    data = Path(__file__).resolve().parent.parent / "spine_ref" / "data"
    changed = {"case": "hypolordosis_32.1", "n_starts": 6, "seed": 1, "simulate": True,
               "spread": False,
               "clip_activation": True, "musclefile": str(data / "musclefile_Cholewicki.xlsx"),
               "forcefile": str(data / "LoadLift.xlsx"),
               # the future-work fields (issue 12), in their serialised form
               "loads": [{"magnitude_N": 100.0, "body": 0, "point": [0.05, 0.2, 0.2302]}],
               "posture": {"flexion_deg": 10.0},
               "exclude": ["latissimus dorsi"],
               "stiffness_law": {"kind": "series", "kappa": 30.0},
               "solver": "sqp"}
    for f in fields(Scenario):
        if f.name == "readings" or f.name.endswith("_sha256"):   # hashes: filled from the file
            continue
        old = getattr(base, f.name)
        v = changed[f.name] if f.name in changed else old * 1.5 + 0.25
        d = canonical_scenario({**base.to_dict(), f.name: v})
        assert point_key(d, "e", "v1") != k0, f.name
    rchanged = {"name": "other", "muscle_mass_length": "rest_normal", "load_kind": "follower",
                "load_height_m": 0.25, "load_anterior_m": 0.3, "load_anterior_from": "global",
                "stability_at_zero_delay": "Ji", "reflex_limit_in_stable": True,
                "disc_model": "off", "reflex_scaling": "alpha0", "muscle_density_kg_m3": 1000.0,
                "qcrit_table_5_2_counts": "Ji"}
    for f in fields(Readings):
        if f.name == "lordosis_form":   # one choice only (spine_ref/model/readings.py)
            continue
        rd = {**base.readings.to_dict(), f.name: rchanged[f.name]}
        d = canonical_scenario({**base.to_dict(), "readings": rd})
        assert point_key(d, "e", "v1") != k0, f"readings.{f.name}"
    assert point_key(d0, "e", "v2") != k0          # code version
    assert point_key(d0, "other", "v1") != k0      # evaluator
    # same scenario written with an int where the field is a float: same key
    assert point_key(canonical_scenario({**base.to_dict(), "q": 20}), "e", "v1") == k0
    assert code_version() == code_version() and "+" in code_version()


def test_key_depends_on_file_content_not_path(tmp_path):
    """The same spreadsheets copied to two folders (two checkouts) give one key; the stored
    definition keeps each path; an edited spreadsheet gives another key (its content hash)."""
    import shutil

    from openpyxl import load_workbook

    data = Path(__file__).resolve().parent.parent / "spine_ref" / "data"
    defs = {}
    for where in ("checkout_a", "checkout_b/deeper"):
        d = tmp_path / where
        d.mkdir(parents=True)
        for name in ("musclefile_Cholewicki.xlsx", "LoadLift.xlsx"):
            shutil.copyfile(data / name, d / name)
        defs[where] = canonical_scenario(Scenario(
            simulate=False, musclefile=str(d / "musclefile_Cholewicki.xlsx"),
            forcefile=str(d / "LoadLift.xlsx")).to_dict())
    a, b = defs["checkout_a"], defs["checkout_b/deeper"]
    assert a["musclefile"] != b["musclefile"] and a["forcefile"] != b["forcefile"]
    assert a["musclefile"].startswith(str(tmp_path / "checkout_a"))      # path kept for the user
    assert point_key(a, "e", "v1") == point_key(b, "e", "v1")
    # no file at all: a different key (the hashes go from None to a digest)
    assert point_key(canonical_scenario(Scenario(simulate=False).to_dict()), "e", "v1") \
        != point_key(a, "e", "v1")
    # one changed cell in b's copy of each spreadsheet: a different key
    for name, kind in (("musclefile_Cholewicki.xlsx", "musclefile"), ("LoadLift.xlsx", "forcefile")):
        p = tmp_path / "checkout_b/deeper" / name
        saved = p.read_bytes()
        wb = load_workbook(p)
        ws = wb.worksheets[0]
        cell = next(c for row in ws.iter_rows() for c in row if isinstance(c.value, (int, float)))
        cell.value = cell.value + 1
        wb.save(p)
        changed = canonical_scenario({**b, f"{kind}_sha256": None})   # hash filled from the file
        assert changed[f"{kind}_sha256"] != b[f"{kind}_sha256"]
        assert point_key(changed, "e", "v1") != point_key(a, "e", "v1"), kind
        p.write_bytes(saved)


def test_disc_stiffness_scale_is_bit_for_bit_at_one_and_scales_IKp_IKt():
    from spine_ref.pipeline.spine_main import scenario_model
    m1 = scenario_model(Scenario(simulate=False))
    m2 = scenario_model(Scenario(simulate=False, disc_stiffness_scale=2.0))
    assert m1.params == scenario_model(Scenario(disc_stiffness_scale=1.0)).params
    # docs/model.md §6: 50 N·m/rad planar and twist in the thesis case
    assert (m1.params.IKp, m1.params.IKt) == (50.0, 50.0)
    assert (m2.params.IKp, m2.params.IKt) == (100.0, 100.0)
    with pytest.raises(SpineRefInputError, match="disc_stiffness_scale"):
        Scenario(disc_stiffness_scale=-1.0)


# ------------------------------------------------------------------------ store
def test_store_put_is_idempotent_and_exports_flat_csv(tmp_path):
    st = SQLiteStore(tmp_path / "s.sqlite")
    row = {"key": "k1", "code_version": "v", "evaluator": "e", "sweep": "s",
           "definition_json": json.dumps({"q": 1.0, "readings": {"load_kind": "dead"}}),
           "status": "ok", "verdict": "stable", "result_json": "{}",
           "scalars": {"y": 2.0, "z": math.nan, "w": math.inf}}
    assert st.put(row) is True
    assert st.put({**row, "scalars": {"y": 99.0}}) is False   # never overwritten
    assert st.count() == 1
    (r,) = st.rows()
    assert (r["y"], r["z"], r["w"]) == (2.0, None, math.inf)
    p = export_rows(list(st.rows()), tmp_path / "out.csv")
    head = p.read_text().splitlines()[0].split(",")
    assert {"key", "verdict", "y", "def.q", "def.readings.load_kind"} <= set(head)
    # Parquet: the same table as the CSV, read back by pyarrow (an independent reader)
    import csv

    import pyarrow.parquet as pq
    q = export_rows(list(st.rows()), tmp_path / "out.parquet")
    pt = pq.read_table(q).to_pylist()
    with open(p, newline="", encoding="utf-8") as fh:
        ct = list(csv.DictReader(fh))
    assert len(pt) == len(ct) == 1 and list(pt[0]) == head
    assert (pt[0]["y"], pt[0]["z"], pt[0]["w"]) == (2.0, None, math.inf)
    assert pt[0]["key"] == ct[0]["key"] and pt[0]["def.q"] == float(ct[0]["def.q"])


def test_bad_spec_names_the_file_and_key(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[design]\nmethod = "fancy"\n[factors]\nq = [1, 2]\n')
    with pytest.raises(SpineRefInputError, match=r"bad\.toml.*design\.method"):
        load_spec(p)
    p.write_text('[design]\nmethod = "grid"\nlevels = 2\n[factors]\nq = [2, 1]\n')
    with pytest.raises(SpineRefInputError, match=r"factors\.q.*lo < hi"):
        load_spec(p)
    p.write_text('[design]\nmethod = "grid"\nlevels = 2\n[factors]\nnot_a_field = [1, 2]\n')
    with pytest.raises(SpineRefInputError, match="design point 0.*not_a_field"):
        run_sweep(p, SQLiteStore(":memory:"), SerialExecutor())


# ------------------------------------------------------------------------ SALib through the machinery
def test_sobol_indices_of_ishigami_match_closed_form(tmp_path):
    a, b, pi = 7.0, 0.1, math.pi
    # closed form (Sobol' & Levitan 1999; Saltelli et al. 2008, §4.2): variances of the parts
    V1 = 0.5 * (1 + b * pi ** 4 / 5) ** 2
    V2 = a ** 2 / 8
    V13 = b ** 2 * pi ** 8 * 8 / 225
    V = V1 + V2 + V13
    S1 = np.array([V1, V2, 0.0]) / V
    ST = np.array([V1 + V13, V2, V13]) / V
    spec = {"name": "ishigami", "outputs": ["y"], "design": {"method": "sobol", "n": 256, "seed": 3},
            "factors": {f"x{i}": [-pi, pi] for i in (1, 2, 3)}}
    run = run_sweep(spec, SQLiteStore(":memory:"), SerialExecutor(),
                    evaluator=Evaluator("ishigami", ishigami), progress=lambda m: None)
    assert run.complete and run.computed == 256 * 5
    r = analyse(run, num_resamples=200)["y"]
    # Saltelli/Jansen estimators at N = 256: bootstrap 95 % half-widths ≈ 0.04–0.1; the seeded
    # estimate must lie within 3 half-widths (≈ 6 standard errors) of the closed form
    assert np.all(np.abs(r["S1"] - S1) <= 3 * r["S1_conf"] + 1e-12), (r["S1"], S1, r["S1_conf"])
    assert np.all(np.abs(r["ST"] - ST) <= 3 * r["ST_conf"] + 1e-12), (r["ST"], ST, r["ST_conf"])
    assert np.argmax(r["S1"]) == 1 and np.argmax(r["ST"]) == 0   # the known ranking
    out = write_outputs(run, tmp_path / "out")
    assert (out / "indices.png").exists() and (out / "indices.csv").exists()


def test_morris_effects_of_a_linear_function_are_its_coefficients(tmp_path):
    spec = {"name": "lin", "outputs": ["y"], "design": {"method": "morris", "n": 6, "seed": 1},
            "factors": {"a": [0.0, 1.0], "b": [-1.0, 3.0], "c": [10.0, 12.0]}}
    run = run_sweep(spec, SQLiteStore(":memory:"), SerialExecutor(),
                    evaluator=Evaluator("linear", linear), progress=lambda m: None)
    r = analyse(run)["y"]
    # elementary effect of factor i = coefficient × its range, the same on every trajectory
    # (round-off of the unit-cube scaling, ~1e-15 relative)
    np.testing.assert_allclose(r["mu"], [3.0, -8.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(r["mu_star"], [3.0, 8.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(r["sigma"], 0.0, atol=1e-12)


def test_morris_from_partial_trajectories_equals_salib_when_complete(tmp_path):
    from spine_ref.studies.sweep import morris_partial
    spec = {"name": "ishm", "outputs": ["y"], "design": {"method": "morris", "n": 8, "seed": 2},
            "factors": {f"x{i}": [-math.pi, math.pi] for i in (1, 2, 3)}}
    run = run_sweep(spec, SQLiteStore(":memory:"), SerialExecutor(),
                    evaluator=Evaluator("ishigami", ishigami), progress=lambda m: None)
    r = analyse(run)["y"]                      # SALib (every point finite)
    p = morris_partial(run.spec.problem, run.X, run.Y("y"))
    for key in ("mu", "mu_star", "sigma"):     # same definition: equal to round-off
        np.testing.assert_allclose(p[key], r[key], rtol=1e-12, atol=1e-12)
    assert p["n_effects"] == [8, 8, 8]
    # a non-finite point removes its two steps only (the 2nd point of trajectory 0)
    Y = run.Y("y")
    Y[1] = math.nan
    q = morris_partial(run.spec.problem, run.X, Y)
    assert q["n_used"] == 24 - 2


# ------------------------------------------------------------------------ Dask: resume, failures
def _spec(tmp_path, n, **extra):
    return {"name": "count", "outputs": ["y"], "design": {"method": "grid", "levels": n},
            "base": {"log": str(tmp_path), **extra}, "factors": {"x": [0.0, float(n - 1)]}}


class _Ev:
    """The counted evaluator with the point index added to its definition (for the log)."""

    def __init__(self, die_at=None):
        self.die_at = die_at

    def canon(self, d):
        i = int(round(d["x"]))
        return {**d, "i": i, **({"die": True} if i == self.die_at else {})}

    name = "counted"
    fn = staticmethod(counted)


def test_killed_worker_loses_only_its_point_which_is_retried(tmp_path, cluster):
    store = SQLiteStore(tmp_path / "k.sqlite")
    run = run_sweep(_spec(tmp_path, 8, store=str(tmp_path / "k.sqlite")), store, cluster, evaluator=_Ev(die_at=3),
                    progress=lambda m: None)
    assert (tmp_path / "died").exists()                 # a worker really died
    assert run.complete and store.count() == 8
    fin = _lines(tmp_path, "finished")
    assert sorted(map(int, fin)) == list(range(8))      # every point finished exactly once
    assert _lines(tmp_path, "started").count("3") == 2  # the killed one was started again
    assert run.Y("y").tolist() == [float(i * i) for i in range(8)]


def test_interrupted_sweep_resumes_without_computing_anything_twice(tmp_path, cluster):
    store = SQLiteStore(tmp_path / "r.sqlite")
    spec = _spec(tmp_path, 12, sleep=0.05)
    seen = []
    first = run_sweep(spec, store, cluster, evaluator=_Ev(), progress=lambda m: None,
                      should_stop=lambda: store.count() >= 4)
    assert not first.complete
    n1 = store.count()
    assert 4 <= n1 < 12 and n1 == first.computed
    second = run_sweep(spec, store, cluster, evaluator=_Ev(), progress=seen.append)
    assert second.complete and second.reused == n1 and second.computed == 12 - n1
    assert store.count() == 12
    assert sorted(map(int, _lines(tmp_path, "finished"))) == list(range(12))  # once each
    assert any("from the store" in m and "ETA" in m for m in seen)
    third = run_sweep(spec, store, cluster, evaluator=_Ev(), progress=lambda m: None)
    assert third.computed == 0 and len(_lines(tmp_path, "finished")) == 12


# ------------------------------------------------------------------------ real scenarios
def _scenarios(n):
    qs = [8.0, 12.0, 20.0, 30.0, 40.0]
    out = [Scenario(simulate=False, n_starts=1, q=q) for q in qs]
    out += [Scenario(simulate=False, n_starts=1, q=q, load_N=150.0, Gp=5.0) for q in qs]
    return out[:n]


def _untimed(o):
    if isinstance(o, dict):
        return {k: _untimed(v) for k, v in o.items() if k != "time_s"}
    if isinstance(o, list):
        return [_untimed(v) for v in o]
    return o


def _same_as_one_by_one(tmp_path, cluster, n):
    scen = _scenarios(n)
    spec = {"name": "eq", "design": {"method": "grid", "levels": n},
            "factors": {"i": {"bounds": [0, n - 1], "type": "int"}}}
    by_i = {i: canonical_scenario(sc.to_dict()) for i, sc in enumerate(scen)}
    ev = Evaluator("spine_ref.sweep.evaluate_scenario", evaluate_scenario, lambda d: by_i[d["i"]])
    run = run_sweep(spec, SQLiteStore(tmp_path / "eq.sqlite"), cluster, evaluator=ev,
                    progress=lambda m: None)
    assert run.complete and run.computed == n
    assert len({r["worker"] for r in run.rows.values()}) == 2   # both workers took part
    for k, sc in zip(run.keys, scen):
        ref = scenario_row(run_scenario(sc))
        got = run.rows[k]
        for name, v in ref["scalars"].items():
            assert got[name] == (None if math.isnan(v) else v), name   # bit for bit
        assert got["verdict"] == ref["verdict"]
        # everything but the wall-clock times of the optimiser starts
        assert _untimed(json.loads(got["result_json"])) == _untimed(
            json.loads(json.dumps(ref["result"], default=str)))


def test_dask_sweep_equals_running_the_scenarios_one_by_one(tmp_path, cluster):
    _same_as_one_by_one(tmp_path, cluster, 4)


@pytest.mark.slow
def test_dask_sweep_of_ten_scenarios_equals_one_by_one(tmp_path, cluster):
    _same_as_one_by_one(tmp_path, cluster, 10)


def test_cli_sweep_runs_and_resumes(tmp_path, capsys):
    from spine_ref.cli import main
    spec = tmp_path / "tiny.toml"
    spec.write_text('name = "tiny"\n[base]\nsimulate = false\nn_starts = 1\n'
                    '[design]\nmethod = "grid"\nlevels = 2\n[factors]\nq = [15.0, 25.0]\n')
    args = ["sweep", str(spec), "--serial", "--out", str(tmp_path), "--export",
            str(tmp_path / "x.csv"), "--no-plots"]
    assert main(args) == 0
    assert "2 points, 2 computed, 0 from the store" in capsys.readouterr().out
    # the load the run's times were measured under: at its first and last report at least
    ld = json.loads((tmp_path / "tiny" / "sweep.json").read_text(encoding="utf-8"))["load_1min"]
    assert ld["samples"] >= 2 and ld["min"] <= ld["mean"] <= ld["max"]
    assert ld["cores"] == os.cpu_count()
    assert main(args) == 0
    assert "2 points, 0 computed, 2 from the store" in capsys.readouterr().out
    assert (tmp_path / "tiny" / "indices.md").exists() and (tmp_path / "x.csv").exists()


def test_progress_samples_the_load_at_most_every_interval(monkeypatch):
    """Progress samples the 1-min load at the forced (first and last) reports and, between, not
    more often than LOAD_EVERY_S: a report 1 ms short of the interval adds no sample, one at the
    interval does."""
    from spine_ref.studies import sweep as sw
    clock = {"t": 100.0}
    monkeypatch.setattr(sw.time, "perf_counter", lambda: clock["t"])
    monkeypatch.setattr(sw.os, "getloadavg", lambda: (clock["t"] / 100.0, 0.0, 0.0))
    pr = sw.Progress(total=10, reused=0, out=lambda m: None, every=0.0)
    pr.update(None, force=True)                       # the first report
    clock["t"] += sw.LOAD_EVERY_S - 1e-3
    pr.update({"verdict": "stable"})
    assert pr.load_samples == [1.0]
    clock["t"] += 1e-3
    pr.update({"verdict": "stable"})
    assert len(pr.load_samples) == 2
    clock["t"] += 1.0
    pr.update(None, force=True)                       # the last report
    assert len(pr.load_samples) == 3
    assert pr.load["samples"] == 3 and pr.load["min"] == 1.0 and pr.load["cores"] == os.cpu_count()


def test_a_sweep_hands_each_load_sample_to_its_checkpoint(monkeypatch):
    """run_sweep's on_load_sample gets the samples so far at each of Progress's samples (the
    Sobol showcase checkpoints its run from it): at the first report, at a report LOAD_EVERY_S
    or more after it, and at the last; a report 1 ms short of the interval, and one 2 s after a
    sample, call nothing (each point here moves a fake clock on by the next step)."""
    from spine_ref.studies import sweep as sw
    clock = {"t": 0.0}
    monkeypatch.setattr(sw.time, "perf_counter", lambda: clock["t"])
    monkeypatch.setattr(sw.os, "getloadavg", lambda: (1.5, 0.0, 0.0))
    steps = iter([sw.LOAD_EVERY_S - 1e-3, 2.0, 2.0])   # reports at 14.999 s, 16.999 s, 18.999 s

    def slow_linear(d):   # each point moves the fake clock on
        clock["t"] += next(steps, 0.0)
        return {"status": "ok", "verdict": "ok", "result": {}, "scalars": {"y": d["a"]}}
    seen = []
    spec = {"name": "lin3", "outputs": ["y"], "design": {"method": "grid", "levels": 3},
            "factors": {"a": [0.0, 1.0]}}
    run = sw.run_sweep(spec, SQLiteStore(":memory:"), SerialExecutor(),
                       evaluator=Evaluator("linear", slow_linear), progress=lambda m: None,
                       on_load_sample=seen.append)
    assert run.computed == 3
    assert [len(x) for x in seen] == [1, 2, 3] and seen[-1] == [1.5, 1.5, 1.5]
    assert run.load["samples"] == 3


def test_studies_run_their_scenario_lists_through_an_executor(monkeypatch):
    from spine_ref.studies import studies
    monkeypatch.setattr(studies, "run_scenario", lambda sc: ("ran", sc.q))
    scen = [replace(studies.BASE, q=q) for q in (1.0, 2.0, 3.0)]
    assert studies.run_scenarios(scen, SerialExecutor()) == studies.run_scenarios(scen) == [
        ("ran", 1.0), ("ran", 2.0), ("ran", 3.0)]


def test_derived_inverse_delay_margin_is_zero_for_delay_independent_stability():
    from spine_ref.studies.sweep import SweepRun
    run = SweepRun(spec=None, X=np.zeros((3, 1)), keys=["a", "b", "c"],
                   rows={"a": {"tau_m_s": math.inf}, "b": {"tau_m_s": 0.25}, "c": {"tau_m_s": None}},
                   computed=0, reused=3, wall_s=0.0, complete=True)
    y = run.Y("inv_tau_m_1_s")
    assert y[0] == 0.0 and y[1] == 4.0 and math.isnan(y[2])


def test_derived_percentile_of_the_delay_margin_by_hand():
    """tau_m_percentile: (midrank − ½)/n over the points with a τm. τm = [0.3, ∞, None, 0.1,
    0.3, 0] has the ranks 3.5, 5, –, 2, 3.5, 1 among n = 5, so the percentiles 0.6, 0.9, NaN,
    0.3, 0.6, 0.1 (ties share their mean rank; ∞ is the top, 0 the bottom)."""
    from spine_ref.studies.sweep import SweepRun
    taus = [0.3, math.inf, None, 0.1, 0.3, 0.0]
    keys = list("abcdef")
    run = SweepRun(spec=None, X=np.zeros((6, 1)), keys=keys,
                   rows={k: {"tau_m_s": t} for k, t in zip(keys, taus)},
                   computed=0, reused=6, wall_s=0.0, complete=True)
    y = run.Y("tau_m_percentile")
    assert math.isnan(y[2])
    assert np.allclose(np.delete(y, 2), [0.6, 0.9, 0.3, 0.6, 0.1], rtol=0, atol=1e-15)
    # a rank off by one (e.g. ties broken, 0.3s at ranks 3 and 4: 0.5 and 0.7) is not this
    assert not np.allclose(np.delete(y, 2), [0.5, 0.9, 0.3, 0.7, 0.1], rtol=0, atol=1e-15)
