"""Regenerate the numbers of docs/performance.md, section "f(x) for one state: the compiled
kernel" (issue 10): one pytest-benchmark run of tests/test_bench_state_derivative.py (numpy f(x),
the numba kernel, the delayed-reflex RHS both ways, Pinocchio crba + rnea) and of the 5 s trunk
simulation with either right-hand side (tests/test_bench_delay.py), side by side; prints the
markdown table with the ratios and the machine load (``uptime`` before and after).

Usage: ``PYTHONPATH=$PWD nice -n 10 python tools/bench_fast_rhs.py [--no-sim]``
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "(uptime not available)"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    targets = ["tests/test_bench_state_derivative.py"]
    if "--no-sim" not in argv:
        targets.append("tests/test_bench_delay.py::test_bench_spinedyn_trunk_5s")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        before = _uptime()
        cmd = [sys.executable, "-m", "pytest", *targets, "--benchmark-enable",
               "--benchmark-columns=min,median,rounds", f"--benchmark-json={out}", "-q"]
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        after = _uptime()
        if r.returncode != 0:
            print(r.stdout[-4000:], r.stderr[-4000:])
            return r.returncode
        data = json.loads(out.read_text())
    st = {b["name"]: b["stats"] for b in data["benchmarks"]}
    mi = {k: v["min"] for k, v in st.items()}
    me = {k: v["median"] for k, v in st.items()}
    ro = {k: v["rounds"] for k, v in st.items()}
    mach = data["machine_info"]
    print(f"Machine: {mach.get('cpu', {}).get('brand_raw', mach.get('processor'))}, "
          f"{os.cpu_count()} cores, Python {mach['python_version']}; "
          f"date {data['datetime'][:16].replace('T', ' ')} UTC")
    print(f"uptime before: `{before}`  ")
    print(f"uptime after: `{after}`")
    print()
    pin = "test_pinocchio_crba_rnea_single"
    rows = [("f(x) numpy, one state (spineacc.state_derivative)", "test_f_single"),
            ("f(x) numba, one state (fast_rhs.state_derivative)", "test_f_single_numba"),
            ("reflex RHS numpy, one state (spineacc.state_derivative_reflex)",
             "test_f_reflex_single"),
            ("reflex RHS numba, one state (fast_rhs.reflex_function, as spinedyn calls it)",
             "test_f_reflex_single_numba"),
            ("Pinocchio crba + rnea, one state", pin)]
    print("| benchmark | min | median | rounds | min / Pinocchio min |")
    print("|---|---|---|---|---|")
    for label, k in rows:
        print(f"| {label} | {mi[k] * 1e6:.1f} µs | {me[k] * 1e6:.1f} µs | {ro[k]} | "
              f"{mi[k] / mi[pin]:.1f}× |")
    pinb = "test_pinocchio_crba_rnea_1000"
    for label, k in [("f(x) numpy, batch of 1000", "test_f_batch_1000"),
                     ("f(x) numba, batch of 1000", "test_f_batch_1000_numba"),
                     ("Pinocchio crba + rnea, 1000 states (Python loop)", pinb)]:
        print(f"| {label} | {mi[k] * 1e3:.2f} ms | {me[k] * 1e3:.2f} ms | {ro[k]} | "
              f"{mi[k] / mi[pinb]:.1f}× (per state {mi[k] * 1e3:.1f} µs) |")
    sims = {k: v for k, v in mi.items() if k.startswith("test_bench_spinedyn_trunk_5s")}
    for k in sorted(sims):
        print(f"| spinedyn 5 s trunk simulation, `{k.split('[')[1][:-1]}` right-hand side | "
              f"{mi[k]:.2f} s | {me[k]:.2f} s | {ro[k]} | — |")
    print()
    print(f"- f(x) one state: numba / Pinocchio = **{mi['test_f_single_numba'] / mi[pin]:.1f}×** "
          f"(goal ≤ 20×); numpy / numba = {mi['test_f_single'] / mi['test_f_single_numba']:.0f}×.")
    print(f"- reflex RHS one state: numba / Pinocchio = "
          f"{mi['test_f_reflex_single_numba'] / mi[pin]:.1f}×; numpy / numba = "
          f"{mi['test_f_reflex_single'] / mi['test_f_reflex_single_numba']:.0f}×.")
    print(f"- batch of 1000: numpy / numba = "
          f"{mi['test_f_batch_1000'] / mi['test_f_batch_1000_numba']:.1f}×.")
    if len(sims) == 2:
        a = mi["test_bench_spinedyn_trunk_5s[numpy]"]
        b = mi["test_bench_spinedyn_trunk_5s[numba]"]
        print(f"- 5 s simulation: numpy / numba = {a / b:.1f}×.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
