"""Issue 28's delay-margin speed-up, measured side by side, into docs/performance.md (between
``<!-- generated:delay28:start/end -->``): one pytest-benchmark run of
tests/test_bench_delay.py::test_bench_tdinvest_trunk — the thesis trunk's delay margin with the
modal pre-screen before the certified sweep (default since issue 28), the certified sweep alone
(issue 10) and eigenvalues at every swept point. Each benchmark checks its τm by the
pseudospectral reference (the rightmost root crosses the axis at τm).

Usage: ``PYTHONPATH=$PWD nice -n 10 python tools/bench_delay_margin.py [--print]``.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
from bench_issue10 import run_benchmarks, write_generated  # noqa: E402

DOC = ROOT / "docs" / "performance.md"
START, END = "<!-- generated:delay28:start -->", "<!-- generated:delay28:end -->"
TARGETS = ["tests/test_bench_delay.py::test_bench_tdinvest_trunk",
           "--benchmark-min-rounds=10"]
ROWS = [("prescreened", "modal pre-screen + certified sweep (default, issue 28)"),
        ("certified", "certified sweep alone (issue 10; `prescreen=False`)"),
        ("eigvals", "eigenvalues at every swept point (`certify=False`)")]


def fmt(v):
    return f"{v * 1e3:.1f} ms" if v < 1 else f"{v:.2f} s"


def table(st, before, after, data) -> str:
    name = "test_bench_tdinvest_trunk[{}]"
    mi = {k: st[name.format(k)]["min"] for k, _ in ROWS}
    me = {k: st[name.format(k)]["median"] for k, _ in ROWS}
    ro = {k: st[name.format(k)]["rounds"] for k, _ in ROWS}
    mach = data["machine_info"]
    lines = [f"Command: `python tools/bench_delay_margin.py` — one pytest-benchmark run of "
             f"`{TARGETS[0]}` (at least 10 rounds each); OpenBLAS 1 thread. Machine: "
             f"{mach.get('cpu', {}).get('brand_raw', mach.get('processor'))}, {os.cpu_count()} "
             f"cores, Python {mach['python_version']}; "
             f"{data['datetime'][:16].replace('T', ' ')} UTC.",
             f"Load: `{before}` before, `{after}` after.", "",
             "| delay margin of the thesis trunk (tdinvest) | min | median | rounds | "
             "ratio (min / min) |", "|---|---|---|---|---|"]
    for k, label in ROWS:
        ratio = "1" if k == "prescreened" else f"{mi[k] / mi['prescreened']:.2f}× the default"
        lines.append(f"| {label} | {fmt(mi[k])} | {fmt(me[k])} | {ro[k]} | {ratio} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = table(*run_benchmarks(TARGETS))
    print(text)
    if "--print" not in argv:
        write_generated(DOC, START, END, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
