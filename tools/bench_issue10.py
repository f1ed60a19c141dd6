"""Regenerate the summary of issue 10's speed goals in docs/performance.md (between the markers
``<!-- generated:issue10:start/end -->``) from ONE pytest-benchmark run, side by side:

* f(x) for one state — numpy (spineacc), the numba kernel (fast_rhs), Pinocchio crba + rnea;
* the delay margin of the thesis trunk — the modal pre-screen + Gershgorin-certified sweep, the
  certified sweep alone, eigenvalues everywhere;
* one scenario without simulation — today vs the baseline commit (tests/test_bench_scenario_speed.py
  extracts it with git archive), and today in the sweep configuration (spread off).

Usage: ``python tools/bench_issue10.py [--print]`` (``--print``: do not edit the doc). The sweep
time is not measured here: it comes from tools/sensitivity_showcase.py (docs/sensitivity.md).
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
from bench_fast_rhs import _uptime  # noqa: E402  (one definition)

DOC = ROOT / "docs" / "performance.md"
START, END = "<!-- generated:issue10:start -->", "<!-- generated:issue10:end -->"
TARGETS = ["tests/test_bench_state_derivative.py::test_f_single",
           "tests/test_bench_state_derivative.py::test_f_single_numba",
           "tests/test_bench_state_derivative.py::test_pinocchio_crba_rnea_single",
           "tests/test_bench_delay.py::test_bench_tdinvest_trunk",
           "tests/test_bench_optimize.py::test_bench_slsqp_qp",
           "tests/test_bench_scenario_speed.py"]


def run_benchmarks(targets=None) -> tuple[dict, str, str, dict]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        before = _uptime()
        cmd = [sys.executable, "-m", "pytest", *(targets or TARGETS), "--benchmark-enable",
               "-p", "no:cacheprovider",
               "--benchmark-columns=min,median,rounds", f"--benchmark-json={out}", "-q"]
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1")}
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        after = _uptime()
        if r.returncode != 0:
            sys.exit(f"benchmarks failed:\n{r.stdout[-4000:]}\n{r.stderr[-2000:]}")
        data = json.loads(out.read_text())
    st = {b["name"]: {**b["stats"], "extra": b.get("extra_info", {})} for b in data["benchmarks"]}
    return st, before, after, data


def table(st: dict, before: str, after: str, data: dict) -> str:
    mi = {k: v["min"] for k, v in st.items()}
    me = {k: v["median"] for k, v in st.items()}
    ro = {k: v["rounds"] for k, v in st.items()}
    mach = data["machine_info"]

    def fmt(v):
        return f"{v * 1e6:.1f} µs" if v < 1e-3 else (f"{v * 1e3:.1f} ms" if v < 1 else f"{v:.2f} s")

    pin, fnp, fnb = ("test_pinocchio_crba_rnea_single", "test_f_single", "test_f_single_numba")
    tdp, tdc, tde = ("test_bench_tdinvest_trunk[prescreened]", "test_bench_tdinvest_trunk[certified]",
                     "test_bench_tdinvest_trunk[eigvals]")
    base, today, nosp = ("test_bench_scenario_baseline", "test_bench_scenario_today",
                         "test_bench_scenario_today_no_spread")
    rows = [
        ("f(x), one state, numba kernel (fast_rhs)", fnb, f"{mi[fnb] / mi[pin]:.1f}× Pinocchio",
         "≤ 20× Pinocchio", "yes" if mi[fnb] / mi[pin] <= 20 else "**no**"),
        ("f(x), one state, numpy (spineacc, the reference)", fnp,
         f"{mi[fnp] / mi[pin]:.0f}× Pinocchio", "", ""),
        ("Pinocchio crba + rnea, one state", pin, "1", "", ""),
        ("delay margin of the thesis trunk, modal pre-screen + certified sweep (default, issue 28)",
         tdp, f"{mi[tde] / mi[tdp]:.2f}× faster than eigvals everywhere", "", ""),
        ("delay margin of the thesis trunk, certified sweep alone (issue 10)", tdc,
         f"{mi[tde] / mi[tdc]:.2f}× faster than eigvals everywhere", "", ""),
        ("delay margin of the thesis trunk, eigvals at every swept point", tde, "1", "", ""),
        ("one scenario without simulation, today with spread off — the baseline's work "
         "(Jacobians, 5-start optimisation, delay margin)", nosp,
         f"{mi[base] / mi[nosp]:.2f}× faster than the baseline", "5× faster",
         "yes" if mi[base] / mi[nosp] >= 5 else "**no**"),
        ("one scenario without simulation, baseline commit (no optimum_spread yet)", base, "1",
         "", ""),
        ("one scenario, today, default spread on (+ the other starts' delay margins, issue 7: "
         "more work than the baseline)", today, f"{mi[base] / mi[today]:.2f}× the baseline's speed",
         "", ""),
    ]
    qb, qn = "test_bench_slsqp_qp[with bounds]", "test_bench_slsqp_qp[no bounds]"
    for label, k in [("SLSQP alone, synthetic QP of the trunk's size, with the 0 ≤ α ≤ 1 bounds", qb),
                     ("the same QP without bounds", qn)]:
        nit = st[k]["extra"].get("nit")
        rows.append((f"{label} ({nit} iterations)", k,
                     f"{mi[k] / nit * 1e3:.2f} ms per iteration" if nit else "", "", ""))
    lines = [f"Command: `python tools/bench_issue10.py` — one pytest-benchmark run of "
             f"{', '.join('`' + x + '`' for x in TARGETS)}; OpenBLAS 1 thread. "
             f"Machine: {mach.get('cpu', {}).get('brand_raw', mach.get('processor'))}, "
             f"{os.cpu_count()} cores, Python {mach['python_version']}; "
             f"{data['datetime'][:16].replace('T', ' ')} UTC.",
             f"Load: `{before}` before, `{after}` after.", "",
             "| what | min | median | rounds | ratio (min / min) | goal | met? |",
             "|---|---|---|---|---|---|---|"]
    for label, k, ratio, goal, met in rows:
        lines.append(f"| {label} | {fmt(mi[k])} | {fmt(me[k])} | {ro[k]} | {ratio} | {goal} | {met} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = table(*run_benchmarks())
    print(text)
    if "--print" in argv:
        return 0
    write_generated(DOC, START, END, text)
    return 0


def write_generated(path: Path, start: str, end: str, text: str) -> None:
    """Replace what lies between the markers ``start`` … ``end`` of ``path`` by ``text``
    (atomically: a temporary sibling renamed over the file)."""
    doc = path.read_text(encoding="utf-8")
    if start not in doc:
        sys.exit(f"{path}: markers {start} … {end} not found")
    doc = re.sub(re.escape(start) + ".*?" + re.escape(end), lambda m: f"{start}\n{text}\n{end}",
                 doc, flags=re.S)
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(doc, encoding="utf-8")
    os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(main())
