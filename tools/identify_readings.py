"""Identification study (issue 7): which readings of the OPEN points reproduce which published
numbers. Writes ``docs/reproduction_identification.json`` (all computed optima, cached: a rerun
never recomputes) and ``docs/reproduction.md`` (the write-up, generated from the JSON).

    PYTHONPATH=$PWD nice -n 5 python tools/identify_readings.py [--stage train|test|all] [-j 2]

Protocol (guard against fitting): the readings are chosen on the TRAINING numbers only — the four
unloaded lordosis powers (ch.5) and the stiffness study's power and force at q = 0.9 and q = 40
(ch.4) — and then shown, unchanged, on the TEST numbers: the four loaded lordosis powers (ch.5),
the critical gains (ch.4 and Table 5-2) and the qualitative claims.

Search (every discrete combination, pruned only by a training number that rules a combination out
for every value of the remaining readings):

1. unloaded (no load: the load readings cannot matter): muscle_mass_length × stability_at_zero_delay
   × disc_model, 4 cases each; density enters as the exact factor ρ/1059.7 (the cost is linear in
   the masses and the constraints do not contain them, so the optimum α is unchanged — checked in
   tests/test_readings.py), so both densities of the text/field (1059.7 Bhargava/OpenSim, 1000 water)
   are evaluated without re-optimising;
2. loaded, normal lordosis, q = 40 and q = 0.9: load_kind × load_anterior_from (12 combinations) for
   the surviving (stability, disc, mass) readings;
3. two continuous parameters at most: load height h and anterior offset a on the grids
   H_GRID × A_GRID, for the surviving load kinds and references.
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from multiprocessing import Pool
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from spine_ref.readings import READING_SETS, Readings  # noqa: E402
from spine_ref.reproduce import Cache, critical_gain, optimum  # noqa: E402

CACHE = ROOT / "docs" / "reproduction_identification.json"
SPEC = READING_SETS["spec"]
UNLOADED = {"hypolordosis_10": 4.59, "hypolordosis_32.1": 1.8, "hyperlordosis_84.1": 58.2,
            "hyperlordosis_89": 49.57}
LOADED = {"hypolordosis_10": 16.7, "hypolordosis_32.1": 16.48, "hyperlordosis_84.1": 60.83,
          "hyperlordosis_89": 46.65}
STIFF = {0.9: (99.18, 3615.0), 40: (35.07, 1583.0)}
DENSITIES = (1059.7, 1000.0)
H_GRID = (0.2302, 0.26, 0.30, 0.35, 0.40)     # m above body 0's origin (T12/L1), at q = 0.9
#: body-fixed anterior coordinate y of the load point (m), at q = 40: 0.20 from the axis (spec),
#: 0.217 = lb + 0.20 (body0_surface), 0.22, 0.24; plus the discrete references of stage 2
A_GRID = (0.20, 0.217, 0.22, 0.24)


def _job(args):
    kind, kw = args
    cache = Cache(None)
    t0 = time.perf_counter()
    if kind == "optimum":
        r = optimum(cache=cache, delay=False, **kw)
    else:
        r = critical_gain(cache=cache, **kw)
    return kind, kw, r, time.perf_counter() - t0


def run_jobs(jobs, cache: Cache, n_proc: int):
    """Run (kind, kwargs) jobs not yet in the cache, n_proc ways, printing progress."""
    todo = []
    for kind, kw in jobs:
        k = _cache_key(kind, kw)
        if cache.get(k) is None:
            todo.append((kind, kw))
    print(f"{len(jobs)} jobs, {len(todo)} to compute", flush=True)
    if not todo:
        return
    def handle(i, res):
        kind, kw, r, dt = res
        cache.put(_cache_key(kind, kw), r)
        rd = kw["readings"]
        print(f"[{i}/{len(todo)}] {kind} {kw.get('case')} {kw.get('load_N')} N q={kw.get('q')} "
              f"{Readings.from_dict(rd).differences()} → "
              f"{r.get('power_W', r.get('q_critical'))} ({dt:.1f} s)", flush=True)
    if n_proc <= 1:
        for i, j in enumerate(todo, 1):
            handle(i, _job(j))
    else:
        with Pool(n_proc) as pool:
            for i, res in enumerate(pool.imap_unordered(_job, todo), 1):
                handle(i, res)


def _cache_key(kind, kw):
    from spine_ref.reproduce import _key
    kw = dict(kw)
    rd = dict(kw.pop("readings"))
    rd.pop("name", None)
    return _key(kind, **kw, readings=rd)


def opt_job(case, load_N, q, rd: Readings):
    return ("optimum", {"case": case, "load_N": float(load_N), "q": float(q),
                        "readings": rd.to_dict()})


def lookup(cache, case, load_N, q, rd):
    return cache.get(_cache_key(*opt_job(case, load_N, q, rd)))


# ------------------------------------------------------------------------------ stages
def stage1_jobs():
    """Unloaded: mass length × stability × disc, the four published cases (density analytic)."""
    out = []
    for ml, st, disc in itertools.product(("rest_case", "rest_normal"), ("Ji+Jd", "Ji"),
                                          ("spec", "off")):
        rd = SPEC.with_(name="id", muscle_mass_length=ml, stability_at_zero_delay=st,
                        disc_model=disc)
        out += [opt_job(c, 0.0, 20.0, rd) for c in UNLOADED]
    return out


def stage2_jobs(survivors):
    """Loaded normal lordosis, q = 40 and 0.9: every load kind × anterior reference."""
    out = []
    for base in survivors:
        for kind, frm in itertools.product(("dead", "follower", "towards_pelvis"),
                                           ("body0_axis", "source_frame", "global", "chest_wall")):
            rd = base.with_(name="id", load_kind=kind, load_anterior_from=frm)
            out += [opt_job("normal_58.1", 200.0, q, rd) for q in STIFF]
    return out


def stage1_min_jobs():
    """Unloaded, pruning form: hypolordosis 10° for every (mass length, stability, disc)
    combination (it rules a combination out for both densities), the four cases for the rest."""
    out = []
    for ml, st, disc in itertools.product(("rest_case", "rest_normal"), ("Ji+Jd", "Ji"),
                                          ("spec", "off")):
        rd = SPEC.with_(name="id", muscle_mass_length=ml, stability_at_zero_delay=st,
                        disc_model=disc)
        out.append(opt_job("hypolordosis_10", 0.0, 20.0, rd))
    # the four cases under the surviving readings are rows of docs/reproduction/spec (the spec
    # reproduction computes them; not recomputed here)
    return out


def stage3_jobs():
    """Load point on the grids: q = 40 over the anterior offsets (h at T4; for a dead vertical
    load the reference moment does not depend on h, checked at one second h), q = 0.9 over
    the heights at the offset that q = 40 selects."""
    out = []
    for frm, a in (("body0_surface", 0.20), ("body0_axis", 0.22), ("body0_axis", 0.24)):
        out.append(opt_job("normal_58.1", 200.0, 40.0, SPEC.with_(name="id", load_anterior_from=frm,
                                                                 load_anterior_m=a)))
    out.append(opt_job("normal_58.1", 200.0, 40.0, SPEC.with_(
        name="id", load_anterior_from="body0_surface", load_height_m=0.30)))
    for h in (0.2302, 0.26, 0.30, 0.35, 0.40):
        out.append(opt_job("normal_58.1", 200.0, 0.9, SPEC.with_(
            name="id", load_anterior_from="body0_surface", load_height_m=h)))
    return out


def stage3b_jobs():
    """The other load kinds at the q = 40-selected point, q = 0.9 (stability-binding for dead)."""
    return [opt_job("normal_58.1", 200.0, 0.9, SPEC.with_(name="id", load_kind=k,
                                                         load_anterior_from="body0_surface"))
            for k in ("follower", "towards_pelvis")]


def qdef_jobs():
    """Which definition of "critical stiffness" gives which number: the normal 200 N case under
    the thesis readings with the 60 ms rule part of "stable" (the counts without it are rows of
    docs/reproduction/thesis)."""
    th = READING_SETS["thesis"]
    return [("qcrit", {"case": "normal_58.1", "load_N": 200.0,
                       "readings": th.with_(name="id", reflex_limit_in_stable=True).to_dict()})]


# ------------------------------------------------------------------------------ write-up
def _dev(x, ref):
    return (x - ref) / ref


def _pct(x):
    return f"{100 * x:+.1f} %"


def _diffs(rd_dict):
    d = Readings.from_dict({**rd_dict, "name": "x"}).differences()
    return ", ".join(f"{k} = {v[0]}" for k, v in d.items()) or "spec"


def write_report(cache: Cache):
    """docs/reproduction.md from the cache and the committed reproduction reports."""
    rows = []
    for k, v in cache.data.items():
        if k.startswith("optimum:"):
            rows.append((json.loads(k.split(":", 1)[1]), v))
    L = ["# Which readings of the OPEN points reproduce the thesis (identification study)", "",
         "Generated by `tools/identify_readings.py --stage report` from "
         "`docs/reproduction_identification.json` (every optimum it computed; the script reuses "
         "them) and the reproduction reports `docs/reproduction/{spec,thesis}/reproduction.json` "
         "(`spine-ref reproduce --readings NAME --out docs/reproduction/NAME`). Numbers are "
         "metabolic power P (W) and total muscle force F (N) at the minimum-power optimum, "
         "5 seeded starts (docs/model.md §8).", "",
         "## Protocol: choose on one part, test on the other", "",
         "* **Training** (the readings are chosen on these only): the four unloaded powers "
         "(ch. 5, Figure 3) and the stiffness study's P and F at q = 0.9 and q = 40 (ch. 4).",
         "* **Test** (shown, never used to choose): the four loaded (200 N) lordosis powers, the "
         "critical gains (ch. 4 and Table 5-2) and the qualitative claims.",
         "* Search: every discrete combination of the readings that can change a training number "
         "(below), pruned only where one training number rules a combination out for every value "
         "of the readings not yet fixed; density enters the cost as the exact factor ρ/1059.7 (the "
         "masses appear only in the cost, so the optimal activations do not change; "
         "tests/test_readings.py), so both densities with a reason — 1059.7 kg/m³ (Bhargava et "
         "al. / OpenSim, the spec) and 1000 kg/m³ (water; the round value) — are evaluated "
         "without re-optimising. Continuous parameters (two): the load point's body-fixed "
         f"anterior coordinate y on {list(A_GRID)} m (at q = 40, where only the moment matters) "
         f"and its height h on {list(H_GRID)} m (at q = 0.9, where the load's stiffness "
         "matters; at q = 40 h provably cannot matter, checked at 0.30 m).", ""]
    # ---- stage 1
    L += ["## 1. Unloaded powers (no load: the load readings cannot matter)", "",
          "Hypolordosis 10° (the stability constraint is active there: max Re λ = −1e−6 at the "
          "optimum) for every combination of mass length × stability count × disc model; "
          "P at ρ = 1059.7 and at ρ = 1000 (×1000/1059.7). Published 4.59 W.", "",
          "| readings | P (1059.7) | dev. | P (1000) | dev. |", "| --- | --- | --- | --- | --- |"]
    for kw, v in rows:
        if kw["case"] == "hypolordosis_10" and kw["load_N"] == 0:
            P = v["power_W"]
            if isinstance(P, str):
                L.append(f"| {_diffs(kw['readings'])} | {v['status']} | | | |")
                continue
            P2 = P * 1000 / 1059.7
            L.append(f"| {_diffs(kw['readings'])} | {P:.4g} | {_pct(_dev(P, 4.59))} | {P2:.4g} | "
                     f"{_pct(_dev(P2, 4.59))} |")
    L += ["", "Spec readings, the four cases (from `docs/reproduction/spec/reproduction.json`; "
          "published rounding ±0.005…0.05 W):", "",
          "| case | published | P (1059.7) | dev. | P (1000) | dev. |",
          "| --- | --- | --- | --- | --- | --- |"]
    rep = _load_repro("spec")
    for c, pub in UNLOADED.items():
        if rep is None:
            L.append(f"| {c} | {pub} | (docs/reproduction/spec missing) | | | |")
            continue
        P = rep["values"]["unloaded_P"][c]      # computed by `spine-ref reproduce --readings spec`
        L.append(f"| {c} | {pub} | {P:.4g} | {_pct(_dev(P, pub))} | {P * 1000 / 1059.7:.4g}"
                 f" | {_pct(_dev(P * 1000 / 1059.7, pub))} |")
    L += ["", "**Chosen: ρ = 1000 kg/m³, mass length = the case's own rest length, Ji + Jd counted "
          "at τ = 0, the discs of docs/model.md §6.** Both hypolordosis powers agree within their rounding; "
          "the hyperlordosis ones are 0.4 % and 1.0 % low (there the stability constraint is "
          "inactive, max Re λ ≈ −0.4 1/s, so no stability or disc reading can change them; the "
          "residual is not explained by any reading). Ruled out by the unloaded 10° power for "
          "both densities: the muscle mass from the normal posture's rest length, Ji alone at "
          "τ = 0, no discs (table above).", ""]
    # ---- stage 2/3
    L += ["## 2. Loaded, normal lordosis: load kind × anterior reference (q = 40 and q = 0.9)", "",
          "ρ = 1059.7 in the table (× 0.9437 for 1000). Published (ρ-independent target for "
          "F; for P the ρ = 1000 value): q = 40: P 35.07 W, F 1583 N; q = 0.9: P 99.18 W, "
          "F 3615 N. 'y' is the load point's body-fixed anterior coordinate.", "",
          "| q | load kind | anterior reference | a (m) | h (m) | P (1059.7) | P (1000) | dev. P | "
          "F (N) | dev. F | max Re λ |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- | "
          "--- | --- |"]
    lrows = [(kw, v) for kw, v in rows if kw["load_N"] == 200.0 and kw["case"] == "normal_58.1"]
    lrows.sort(key=lambda t: (-t[0]["q"], t[0]["readings"]["load_anterior_from"],
                              t[0]["readings"]["load_kind"], t[0]["readings"]["load_anterior_m"],
                              t[0]["readings"]["load_height_m"]))
    for kw, v in lrows:
        r = kw["readings"]
        P, F = v["power_W"], v["muscle_force_N"]
        pubP, pubF = STIFF[kw["q"] if kw["q"] != 40.0 else 40]
        if isinstance(P, str):
            L.append(f"| {kw['q']:g} | {r['load_kind']} | {r['load_anterior_from']} | "
                     f"{r['load_anterior_m']:g} | {r['load_height_m']:g} | {v['status']} | | | | | |")
            continue
        P2 = P * 1000 / 1059.7
        L.append(f"| {kw['q']:g} | {r['load_kind']} | {r['load_anterior_from']} | "
                 f"{r['load_anterior_m']:g} | {r['load_height_m']:g} | {P:.4g} | {P2:.4g} | "
                 f"{_pct(_dev(P2, pubP))} | {F:.4g} | {_pct(_dev(F, pubF))} | "
                 f"{v['max_real_eigenvalue']:.2g} |")
    L += ["", "Reading the table (rows computed by stages 2–3 of this script):", "",
          "* **q = 40** (max Re λ ≈ −1 1/s: the stability constraint is inactive) depends only on "
          "the load's moment at the reference posture: load kind and height give identical optima "
          "there (dead = follower to 1e−9 W; h = 0.2302 and 0.30 m identical), so only the "
          "anterior offset matters. The published P = 35.07 W and F = 1583 N need the load point at "
          "body-fixed y between 0.217 and 0.22 m (P and F are not matched by one y to their rounding: "
          "at 0.22 F is exact and P +1.1 %). `body0_surface` (20 cm from the anterior face of body "
          "0's elliptic cylinder, y = lb + 0.20 = 0.217 m, the one reading of the text in this "
          "range) gives P −0.4 %, F −1.5 %; 20 cm from the axis (`spec`) is 8.8 % / 9.4 % low; "
          "`source_frame`, `global` (in the normal case body-fixed y = 0.20 − 0.048 = 0.152 m) and "
          "`chest_wall` are 30–70 % off and ruled out by the q = 40 numbers.",
          "* **q = 0.9**: only the dead load binds the stability constraint (follower and "
          "towards-the-pelvis loads stabilise: max Re λ ≈ −1.4…−3.8 1/s at their optimum, P equal to "
          "q = 40's); the "
          "height moves P by +0.3 % per 3 cm (0.2302 → 0.40 m: +4.6 %), nowhere near the published "
          "99.18 W (+183 % of q = 40). **No load reading reproduces q = 0.9**: the thesis's loaded "
          "model is much less stable than the model of docs/model.md (see 5).", ""]
    L += test_section()
    return L


def _load_repro(name):
    p = ROOT / "docs" / "reproduction" / name / "reproduction.json"
    return json.loads(p.read_text(encoding="utf-8")) if p.is_file() else None


def test_section():
    L = ["## 4. Chosen readings and the test", "",
         "`thesis` = `spec` + density 1000 kg/m³ + load 20 cm from body 0's anterior surface + "
         "Table 5-2 counting Ji alone (reasons: ASSUMPTIONS.md section 0 \"thesis\"). Every "
         "published quantity under `spec` and `thesis` (`spine-ref reproduce`; TRAIN = used to "
         "choose, TEST = not).", "",
         "**`thesis` does not reproduce the thesis.** It reproduces the two unloaded hypolordosis "
         "powers within their rounding and comes within 0.4–1.5 % of the unloaded hyperlordosis "
         "powers and the q = 40 point; the q = 0.9 point, the loaded lordosis powers (test) and "
         "the critical gains (test) stay far off under every reading searched. It is shipped as "
         "the best-supported reading set (each field with a reason from text, data or model, none "
         "tuned), which the sweeps (issue 10) and the OpenSim export (issue 11) take as input.",
         ""]
    docs = {n: _load_repro(n) for n in ("spec", "thesis")}
    if all(docs.values()):
        L += _test_table(docs)
    else:
        L += ["(reproduction reports missing: run `spine-ref reproduce --readings spec --out "
              "docs/reproduction/spec` and the same for thesis)", ""]
    L += ["", "## 5. The critical stiffness: 0.9 (ch. 4) vs 10.9 (Table 5-2)", "",
          "At τ = 0 the delayed reflex is x(t − τ) = x(t): the position reflex adds "
          "fmax·α0·Gp/x0 to each muscle's stiffness — exactly the form of the short-range "
          "stiffness q·fmax·α0/x0 (docs/model.md §7). Hence J_{Ji+Jd}(q, Gp) = J_{Ji}(q + Gp) "
          "(measured on the trunk: equal to 1.2e−7 of ‖J‖, the forward-difference error; "
          "tests/test_reproduce.py). A critical gain counted with the reflex (Ji + Jd, what the "
          "optimisation constrains) and one counted without it (Ji) differ by exactly Gp = 10 "
          "whenever the former is > 0. Chapter 4's 0.9 (stiffness study, q = 0.5 unstable) and "
          "Table 5-2's 10.9 (same case, same load) are the **same stability boundary** under the "
          "two counts: 0.9 + 10 = 10.9. Under the ch. 4 count, Table 5-2 would read −1 / 0.9 / 3 "
          "(32.1° / 58.1° / 84.1°): the hypolordosis case would be stable at q = 0. The readings "
          "`stability_at_zero_delay` (ch. 4) and `qcrit_table_5_2_counts = \"Ji\"` (Table 5-2) "
          "encode this; the 60 ms rule (`reflex_limit_in_stable`) cannot produce the 10-unit "
          "offset (it adds a delay condition, not Gp)" + _qdef_text() + ".", "",
          "What spine_ref gives for the boundary itself (both counts) is in the test table: "
          "with the discs of docs/model.md §6 the model is far more stable than the thesis's — the identity then "
          "says the Ji-count critical gain is at most Gp = 10 for every case where the Ji + Jd "
          "optimum is stable at q = 0.", "",
          "## 6. Findings: what the data rule out", "",
          "* Muscle mass from the normal posture's rest length in every case; Ji alone in the "
          "optimisation's stability constraint; no discs — each by the unloaded 10° power, for "
          "both densities (§1).",
          "* Load references `source_frame`, `global`, `chest_wall`, and 20 cm from the axis — by "
          "P and F at q = 40 (§2).",
          "* Load height as the cause of the q = 0.9 power (§2), and every load kind: the dead load "
          "is already the least stable.",
          "* No reading in the register reproduces the stiffness study's q = 0.9 point (99.18 W, "
          "3615 N) or the critical gains. They need a loaded model much less stable than the model of docs/model.md "
          "(K = 50 N·m/rad discs stabilise the normal 200 N case at q = 0 counting Ji + Jd) yet "
          "with the unloaded 10° power — where the stability constraint is active — reproduced to "
          "0.1 % by the discs of docs/model.md §6. Candidates the text does not let us decide (not shipped as "
          "readings, because any continuous knob would be tuned to these very numbers): the "
          "thesis's disc stiffness under load, or a load whose stiffness differs from a dead "
          "load's.",
          "* The unloaded hyperlordosis powers are 0.4 % / 1.0 % low under every reading; there the "
          "stability constraint is inactive, so neither stability nor disc readings can move "
          "them — a geometric difference (lordosis angles printed to 3 decimals) is the likeliest "
          "cause and is not a reading.", ""]
    L += spread_section({n: d for n, d in docs.items() if d})
    return L


def _qdef_text():
    cache = Cache(CACHE)
    for kind, kw in qdef_jobs():
        r = cache.get(_cache_key(kind, kw))
        if r is not None:
            return (f": measured, with τm ≥ 60 ms part of \"stable\" the normal 200 N case under "
                    f"`thesis` has critical gain {r['q_critical']} ({r['message']})")
    return ""


def _test_table(docs):
    L = []
    train = {"ch4_P_q0.9", "ch4_P_q40", "ch4_F_q0.9", "ch4_F_q40", "ch5_P0_10", "ch5_P0_32.1",
             "ch5_P0_84.1", "ch5_P0_89"}
    L += ["| id | part | published | spec | dev. | within | thesis | dev. | within |",
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    th = {e["id"]: e for e in docs["thesis"]["entries"]}
    for e in docs["spec"]["entries"]:
        t = th[e["id"]]
        def c(x):
            v = x["spine_ref"]
            v = f"{v:.4g}" if isinstance(v, float) else v
            d = x["rel_deviation"]
            d = "—" if d is None or isinstance(d, str) else f"{100 * d:+.1f} %"
            return f"{v} | {d} | {'yes' if x['within'] else '**no**'}"
        pub = "—" if e["published"] is None else f"{e['published']:g}"
        L.append(f"| {e['id']} | {'TRAIN' if e['id'] in train else 'TEST'} | {pub} | {c(e)} | "
                 f"{c(t)} |")
    for n, d in docs.items():
        sm = d["summary"]
        L.append("")
        L.append(f"`{n}`: {sm['numbers_within']}/{sm['numbers']} numbers within tolerance, "
                 f"{sm['qualitative_hold']}/{sm['qualitative']} qualitative claims hold; "
                 f"{d.get('compute_s', d['elapsed_s']):.0f} s of computation.")
    return L


def spread_section(docs):
    L = ["## 7. Non-unique optimum", "",
         "Where several of the 5 starts reach the best power within 1e−5 (relative) with "
         "different activations, the delay margin is not a property of the scenario but of the "
         "start: where the optimum keeps a quasi-static mode on the stability boundary "
         "(max Re λ ≈ −1e−6), activations differing by 1e−3 move τm by a factor of up to 3. "
         "Spread over those starts, rows where τm varies by more than 1 % (also in every "
         "`results.json` as `optimum_spread`, and per row in the REPRODUCTION.md files):", "",
         "| readings | scenario | starts at optimum | max Δα | τm (s) per start | "
         "max Re λ range (1/s) |", "| --- | --- | --- | --- | --- | --- |"]
    items = [(n, k, sp) for n, d in docs.items() for k, sp in d.get("non_unique_optimum", {}).items()
             if sp.get("tau_m_range_s") and sp["tau_m_range_s"][1] > 1.01 * sp["tau_m_range_s"][0]]
    for n, k, sp in items:
        taus = ", ".join(f"{t:.4g}" if isinstance(t, float) else str(t) for t in sp["tau_m_s"])
        ev = [v for v in sp["max_real_eigenvalue"] if isinstance(v, float)]
        L.append(f"| {n} | {k} | {sp['n_same']} | {sp['alpha_max_abs_diff']:.2g} | {taus} | "
                 + (f"{min(ev):.3g}…{max(ev):.3g}" if ev else "—") + " |")
    return L + [""]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stage", default="all", choices=["1", "1m", "2", "3", "3b", "qdef", "all", "report"])
    ap.add_argument("-j", type=int, default=2)
    a = ap.parse_args(argv)
    cache = Cache(CACHE)
    if a.stage in ("1", "all"):
        run_jobs(stage1_jobs(), cache, a.j)
    if a.stage in ("1m",):
        run_jobs(stage1_min_jobs(), cache, a.j)
    if a.stage in ("3", "all"):
        run_jobs(stage3_jobs(), cache, a.j)
    if a.stage in ("2", "all"):
        run_jobs(stage2_jobs([SPEC]), cache, a.j)
    if a.stage in ("qdef", "all"):
        run_jobs(qdef_jobs(), cache, a.j)
    if a.stage in ("3b", "all"):
        run_jobs(stage3b_jobs(), cache, a.j)
    if a.stage in ("report", "all"):
        out = ROOT / "docs" / "reproduction.md"
        text = "\n".join(write_report(cache)) + "\n"
        tmp = out.with_suffix(".md.tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(out)
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
