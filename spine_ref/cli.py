"""Command line: ``spine-ref verify | run | study | reproduce | sweep | golden | oracle | export-osim``.

* ``spine-ref verify`` — run the 33 thesis verification tasks, write VERIFICATION.md and
  verification_report.xlsx (the main job).
* ``spine-ref run`` — one scenario (lordosis case, load, q, b, Gp, Gd): optimum, eigenvalues, delay
  margin, nonlinear delay simulation, plots, JSON/CSV results, and a verdict. Exit status 0 only
  for the verdict "stable" (or with ``--allow-unstable``); the other verdicts exit with their own
  codes (``spine-ref run --help``); 2 is bad input.
* ``spine-ref study`` — the thesis's parameter studies (``spine-ref study --help``), and its
  future-work studies (lateral, flexion, latissimus, stiffness_law; spine_ref/studies_future.py).
* ``spine-ref reproduce [--readings NAME]`` — every published number of the thesis recomputed and
  compared (REPRODUCTION.md, reproduction.json, figures in results/reproduction/NAME/).
* ``spine-ref sweep SPEC.toml`` — a design over scenario fields and readings (grid, random, LHS,
  Morris, Sobol) on Dask, stored in a resumable SQLite store, with SALib's indices.
* ``spine-ref golden --regenerate`` — rewrite the golden arrays, printing what changed.
* ``spine-ref oracle export DIR`` / ``spine-ref oracle compare DIR`` — serve as an oracle for
  another implementation.
* ``spine-ref export-osim PATH`` — the scenario's model as an OpenSim model (docs/opensim.md).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

# Start-up: each command imports the modules it needs inside its own function, so `spine-ref
# --help`, a bad argument and `import spine_ref.cli` answer without loading numpy and scipy (the
# one exception to "imports at the top", docs/architecture.md).


def _progress(msg: str):
    print(msg, file=sys.stderr, flush=True)


def cmd_verify(args) -> int:
    from verification_tasks.registry import all_tasks, run_all

    from .taskfiles import resolve_only
    from .report import _summary, write_markdown, write_xlsx

    only = resolve_only(args.only)   # an unknown id is an error before anything runs or is written
    if getattr(args, "candidate", None):
        return _compare_and_report(args.candidate, only, args.out, args.markdown, args.xlsx,
                                   allow_missing=getattr(args, "allow_missing", False))
    out = _check_report_destination(args.out, args.markdown, args.xlsx)
    tasks = all_tasks()
    results = run_all(only=only, candidate=None, progress=_progress)
    md = write_markdown(results, tasks, out / args.markdown, candidate="spine_ref")
    xl = write_xlsx(results, tasks, out / args.xlsx, candidate="spine_ref")
    bad = [r for r in results if not r.ok and r.status != "not implemented"]
    # the report's own categories (report._summary), so console and report say the same
    print(f"{len(results)} tasks: {_summary(results)}")
    for r in bad:
        print(f"  {r.task_id}: {r.status} {r.message.splitlines()[0] if r.message else ''}")
    print(f"wrote {md} and {xl}")
    return 1 if bad else 0


def _check_report_destination(out, markdown, xlsx) -> Path:
    """The report's folder and files are checked before anything runs (spine_ref.output)."""
    from .files import check_output_dir, check_output_file

    out = check_output_dir(out, "--out")
    check_output_file(out / markdown, "--markdown")
    check_output_file(out / xlsx, "--xlsx")
    return out


def _why(r) -> str:
    """One line saying why a task did not pass: the first failing check (name, error, tol)."""
    bad = [c for c in r.checks if not c.passed]
    if not bad:
        return (r.message.strip().splitlines() or [""])[0]
    c = bad[0]
    more = f" (+{len(bad) - 1} more)" if len(bad) > 1 else ""
    if c.logical:
        return c.name + more
    return f"{c.name}: error {c.error:.3g} > tol {c.tol:.3g}{more}"


def _compare_and_report(directory, only, out, markdown, xlsx, *, allow_missing=False) -> int:
    """Compare a candidate directory (spine_ref.oracle.compare), write the report, print one line
    per task that did not pass and the summary; exit status from oracle.verdict."""
    from verification_tasks.registry import all_tasks

    from . import oracle
    from .report import write_markdown, write_xlsx

    oracle.candidate_base(directory)          # a missing directory is an error, not "0 failed"
    _check_report_destination(out, markdown, xlsx)
    results = oracle.compare(directory, only=only, progress=_progress)
    status, line = oracle.verdict(results, allow_missing=allow_missing)
    stray = oracle.stray_files(directory)
    name = f"outputs in {directory}"
    if allow_missing:
        n = sum(r.status == oracle.NOT_PROVIDED for r in results)
        name += f" (partial candidate, --allow-missing: {n} task(s) not provided, not counted)"
    if stray:
        name += f"; files of no known task ignored: {', '.join(stray)}"
    tasks = all_tasks()
    outd = Path(out)
    md = write_markdown(results, tasks, outd / markdown, candidate=name)
    xl = write_xlsx(results, tasks, outd / xlsx, candidate=name)
    for r in results:
        if not r.ok and not (allow_missing and r.status == oracle.NOT_PROVIDED):
            print(f"  {r.task_id}: {r.status}: {_why(r)}")
    for s in stray:
        print(f"  ignored: {s} (not a task_<id>.npz/.mat/.json of a thesis task)")
    if all(r.status == oracle.NOT_PROVIDED for r in results):
        print(f"no candidate task files (task_<id>.npz/.mat/.json) found in {directory}")
    print(line)
    print(f"wrote {md} and {xl}")
    return status


def cmd_golden(args) -> int:
    from . import golden
    changes = golden.regenerate(only=args.only, progress=_progress)
    print("\n".join(changes) if changes else "no golden array changed")
    return 0


def cmd_oracle(args) -> int:
    from . import oracle
    only = oracle.resolve_only(args.only)
    if args.action == "export":
        from .files import check_output_dir
        check_output_dir(args.directory, "directory")
        d = oracle.export(args.directory, only=only, progress=_progress)
        print(f"wrote inputs, outputs and schema.json to {d}")
        return 0
    return _compare_and_report(args.directory, only, args.out, "ORACLE_COMPARISON.md",
                               "oracle_comparison.xlsx", allow_missing=args.allow_missing)


def cmd_run(args) -> int:
    from .output import check_output_dir, write_results
    from .spine_main import STABLE, Scenario, exit_code, run_scenario

    check_output_dir(args.out)
    if args.scenario:   # a whole Scenario (future-work fields too: loads, posture, exclude, …)
        import json

        from .errors import SpineRefInputError
        try:
            d = json.loads(Path(args.scenario).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise SpineRefInputError(f"cannot read {args.scenario}: {exc}",
                                     parameter="--scenario") from None
        sc = Scenario.from_dict(d.get("scenario", d) if isinstance(d, dict) else d)
    else:
        load = args.load if args.load is not None else (None if args.forcefile else 200.0)
        sc = Scenario(case=args.case, load_N=load, q=args.q, b=args.b, Gp=args.Gp, Gd=args.Gd,
                      n_starts=args.starts, seed=args.seed, t_end=args.time,
                      simulate=not args.no_simulation, spread=not args.no_spread,
                      readings=args.readings,
                      musclefile=args.musclefile, forcefile=args.forcefile)
    for w in sc.warnings:
        print(f"spine-ref: warning: {w}", file=sys.stderr)
    res = run_scenario(sc, progress=_progress)
    folder = write_results(res, args.out, plots=not args.no_plots)
    print(res.summary())
    print(f"results in {folder}")
    if res.verdict == STABLE or args.allow_unstable:
        return 0
    return exit_code(res.verdict)


def cmd_study(args) -> int:
    from .files import check_output_dir
    from .study_runner import run_study

    check_output_dir(args.out)
    folder = run_study(args.name, args.out, n_starts=args.starts, simulate=args.simulate,
                       progress=_progress, readings=args.readings)
    print(f"study results in {folder} (one verdict per scenario in the CSV)")
    return 0


def _exit_codes_help() -> str:
    from .spine_main import VERDICTS
    return "verdicts and exit status:\n" + "\n".join(
        f"  {code:<24} {c:>2}  {what}" for code, (what, c) in
        sorted(VERDICTS.items(), key=lambda kv: kv[1][1])) + (
        "\n  (bad input)               2  the error names the parameter, file, sheet or row\n"
        "--allow-unstable exits 0 for every verdict (the verdict is still printed and in "
        "results.json).")


#: what each study does and how long it takes: wall times of `time spine-ref study NAME` with the
#: defaults (--starts 5, no --simulate), measured on the shared 2-core machine at load average ~15
#: (issue 9): qcritical 50 s, stiffness 245 s, lordosis 300 s; an idle machine is faster
STUDY_HELP = """studies (docs/model.md §11; results in OUT/study_NAME/: CSV with a verdict per scenario, summary.json, plots):
  stiffness  q ∈ {0.9, 1, 2, 4, 5, 10, 15, 20, 25, 30, 35, 40} with 200 N at T4, Gp 10, Gd 0,
             b 2, normal lordosis → metabolic power and muscle force per q, and q_critical
             (12 optimisations + the q_critical search: about 4 minutes)
  lordosis   the five lordosis cases unloaded and with 200 N, q 20 → power per case, right-side
             activations, power share per muscle group, left/right asymmetry; q_critical for
             32.1°, 58.1°, 84.1° with 200 N (10 optimisations + 3 searches: about 5 minutes;
             --simulate adds the D(t) simulations of 32.1°, 58.1°, 84.1°, each ~1 minute)
  qcritical  q_critical of the normal case with 200 N (about 1 minute)
  lateral, flexion, latissimus, stiffness_law
             the thesis's future work (spine_ref/studies_future.py; findings in
             docs/future_work.md): the 200 N load moved right by 0–0.2 m; 0–40° flexion with
             200 N; every case with and without latissimus dorsi; constant vs series
             (activation-dependent) q over the stiffness study's q (5–25 minutes each)
Times: 2-core machine under load, default --starts 5; fewer starts are faster.
q_critical is the smallest q with a stable optimum; with the discs of docs/model.md §6 it is 0 (the discs alone
stabilise; ASSUMPTIONS.md A-11.2). The study exits 0 when it completed; each scenario's verdict
is a column of the CSV."""


def _starts(text: str) -> int:
    from .spine_main import MAX_STARTS
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 1 <= n <= MAX_STARTS:
        raise argparse.ArgumentTypeError(f"must be between 1 and {MAX_STARTS}, got {n}")
    return n


_STARTS_HELP = ("random starts of the optimiser (default 5, the thesis's; 1 to 1000 — fewer "
                "than 5 may miss the best local optimum)")

def cmd_export_osim(args) -> int:
    from .export_osim import export_scenario
    from .spine_main import Scenario

    sc = Scenario(case=args.case, load_N=args.load, q=args.q, b=args.b, Gp=args.Gp, Gd=args.Gd,
                  n_starts=args.starts, seed=args.seed, readings=args.readings)
    files, opt = export_scenario(args.path, sc, optimise=not args.no_activations,
                                 progress=_progress)
    print(f"wrote {files.osim}")
    for f in (files.controls, files.states):
        if f is not None:
            print(f"wrote {f}")
    if opt is not None and not opt.success:
        print(f"no optimum ({opt.status}): exported without activations")
        return 2
    return 0


def cmd_reproduce(args) -> int:
    from .reproduce import reproduce
    out = args.out if args.out is not None else f"results/reproduction/{args.readings}"
    doc = reproduce(args.readings, out, n_proc=args.jobs, use_cache=not args.no_cache,
                    compute=not args.report_only, progress=_progress)
    s = doc["summary"]
    print(f"readings {args.readings}: {s['numbers_within']} of {s['numbers']} published numbers "
          f"within tolerance, {s['qualitative_hold']} of {s['qualitative']} qualitative claims hold "
          f"({doc['elapsed_s']:.0f} s); report in {out}/REPRODUCTION.md")
    return 0
def cmd_sweep(args) -> int:
    from .executor import make_executor
    from .sweep import analyse, load_spec, run_sweep, write_outputs
    from .sweepstore import export_rows

    spec = load_spec(args.spec)
    store = args.store or str(Path(args.out) / f"{spec.name}.sqlite")
    out = Path(args.out) / spec.name
    ex = make_executor("serial" if args.serial else "dask", scheduler=args.scheduler,
                       n_workers=args.workers)
    try:
        run = run_sweep(spec, store, ex, progress=_progress)
    except KeyboardInterrupt:
        print(f"interrupted: finished points are in {store}; run again to resume")
        return 130
    finally:
        ex.close()
    analyse(run)
    write_outputs(run, out, plots=not args.no_plots)
    if args.export:
        export_rows([run.rows[k] for k in dict.fromkeys(run.keys) if k in run.rows], args.export)
    print(f"sweep {spec.name}: {len(set(run.keys))} points, {run.computed} computed, "
          f"{run.reused} from the store, {run.wall_s:.1f} s; store {store}; results in {out}")
    return 0 if run.complete else 2


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="spine-ref", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    v = sub.add_parser("verify", help="run the 33 verification tasks and write the report")
    v.add_argument("--out", default=".", help="folder for VERIFICATION.md and the .xlsx (default .)")
    v.add_argument("--markdown", default="VERIFICATION.md")
    v.add_argument("--xlsx", default="verification_report.xlsx")
    v.add_argument("--only", nargs="+", metavar="TASK", help="only these task ids, e.g. 4.1 9.3a")
    v.add_argument("--candidate", metavar="DIR",
                   help="check another implementation's exported outputs instead of spine_ref's")
    v.add_argument("--allow-missing", action="store_true",
                   help="(with --candidate) a partial candidate: tasks without files are reported "
                        "'not provided' and do not make the exit status non-zero")
    v.set_defaults(fn=cmd_verify)

    r = sub.add_parser("run", help="run one scenario", epilog=_exit_codes_help(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("--case", default="normal_58.1", help="lordosis case or total lordosis (e.g. 32.1)")
    r.add_argument("--load", type=float, default=None,
                   help="load at T4, N (default 200; with --forcefile: every load's magnitude, "
                        "default the sheet's)")
    r.add_argument("--q", type=float, default=20.0, help="stiffness gain q (default 20)")
    r.add_argument("--b", type=float, default=2.0, help="damping gain b (default 2)")
    r.add_argument("--Gp", type=float, default=10.0, help="reflex position gain (default 10)")
    r.add_argument("--Gd", type=float, default=0.0, help="reflex velocity gain (default 0)")
    r.add_argument("--starts", type=_starts, default=5, help=_STARTS_HELP)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--time", type=float, default=5.0, help="simulated time, s (default 5)")
    r.add_argument("--no-simulation", action="store_true")
    r.add_argument("--no-spread", action="store_true",
                   help="skip the delay margins of the other starts that reach the optimum's "
                        "power (results.json optimum_spread; one delay margin per such start)")
    r.add_argument("--readings", default="spec", metavar="NAME",
                   help="named reading set of the OPEN points (spine_ref.readings.READING_SETS; "
                        "default spec)")
    r.add_argument("--musclefile", metavar="X.xlsx",
                   help="your muscle anatomy spreadsheet (sheets 'paths' and 'coordinates', "
                        "metres; default the shipped musclefile_Cholewicki.xlsx)")
    r.add_argument("--forcefile", metavar="Y.xlsx",
                   help="your load spreadsheet (LoadLift layout; default the thesis's load of "
                        "the readings)")
    r.add_argument("--scenario", metavar="FILE",
                   help="a scenario as JSON (Scenario.to_dict(), or a results.json): every field, "
                        "including loads, posture, exclude and stiffness_law; the options above "
                        "are then not used")
    r.add_argument("--no-plots", action="store_true")
    r.add_argument("--allow-unstable", action="store_true",
                   help="exit 0 whatever the verdict")
    r.add_argument("--out", default="results",
                   help="parent folder of the results folder <label>_<hash> (default results)")
    r.set_defaults(fn=cmd_run)

    s = sub.add_parser("study", help="run one of the thesis's studies (minutes each)",
                       description=STUDY_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    from .studies_future import FUTURE_STUDIES
    s.add_argument("name", choices=["stiffness", "lordosis", "qcritical", *FUTURE_STUDIES],
                   help="which study (see above)")
    s.add_argument("--out", default="results", help="parent folder of study_NAME (default results)")
    s.add_argument("--starts", type=_starts, default=5, help=_STARTS_HELP)
    s.add_argument("--simulate", action="store_true", help="also run the nonlinear delay simulations")
    s.add_argument("--readings", default="spec", metavar="NAME",
                   help="named reading set of the OPEN points (default spec)")
    s.set_defaults(fn=cmd_study)

    rp = sub.add_parser("reproduce", help="recompute the thesis's published results and compare")
    rp.add_argument("--readings", default="spec", metavar="NAME",
                    help="named reading set of the OPEN points (spec, thesis, ...; default spec)")
    rp.add_argument("--out", default=None,
                    help="folder for REPRODUCTION.md, reproduction.json, figures and the cache "
                         "(default results/reproduction/<readings>, so sets never overwrite "
                         "each other)")
    rp.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    rp.add_argument("--no-cache", action="store_true", help="recompute everything")
    rp.add_argument("--report-only", action="store_true",
                    help="write the report from the cache only (missing results: not computed)")
    rp.set_defaults(fn=cmd_reproduce)
    w = sub.add_parser("sweep", help="a sensitivity sweep from a TOML spec (spine_ref/sweep.py)")
    w.add_argument("spec", help="sweep spec (TOML; format in spine_ref/sweep.py)")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running Dask scheduler (default: a local cluster)")
    w.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    w.add_argument("--serial", action="store_true", help="run in this process (no Dask)")
    w.add_argument("--store", help="results store (default OUT/<name>.sqlite)")
    w.add_argument("--out", default="sweeps", help="parent folder of the outputs (default sweeps)")
    w.add_argument("--export", metavar="FILE.csv", help="also export the rows (.csv; .parquet "
                   "needs pyarrow)")
    w.add_argument("--no-plots", action="store_true")
    w.set_defaults(fn=cmd_sweep)

    g = sub.add_parser("golden", help="regenerate the golden arrays (prints what changed)")
    g.add_argument("--regenerate", action="store_true", required=True)
    g.add_argument("--only", nargs="+", metavar="TASK")
    g.set_defaults(fn=cmd_golden)

    o = sub.add_parser("oracle", help="export reference inputs/outputs, or compare a candidate")
    o.add_argument("action", choices=["export", "compare"])
    o.add_argument("directory")
    o.add_argument("--only", nargs="+", metavar="TASK")
    o.add_argument("--out", default=".", help="(compare) folder for the comparison report")
    o.add_argument("--allow-missing", action="store_true",
                   help="(compare) a partial candidate: tasks without files are 'not provided' "
                        "and do not fail the run (the report says so)")
    o.set_defaults(fn=cmd_oracle)

    e = sub.add_parser("export-osim", help="write the scenario's model as an OpenSim .osim file "
                       "(+ its optimal activations as controls/states .sto)")
    e.add_argument("path", metavar="PATH", help="output file, must end in .osim")
    e.add_argument("--case", default="normal_58.1", help="lordosis case or total lordosis")
    e.add_argument("--readings", default="spec", metavar="NAME",
                   help="named reading set of the OPEN points (spine_ref.readings.READING_SETS; "
                        "default spec); its load kind and point are exported")
    e.add_argument("--load", type=_nonneg_float, default=200.0, metavar="N",
                   help="load magnitude, N (default 200)")
    e.add_argument("--q", type=float, default=20.0, help="stiffness gain of the optimisation")
    e.add_argument("--b", type=float, default=2.0, help="damping gain of the optimisation")
    e.add_argument("--Gp", type=float, default=10.0)
    e.add_argument("--Gd", type=float, default=0.0)
    e.add_argument("--starts", type=int, default=5, help="optimiser starts (default 5)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--no-activations", action="store_true",
                   help="export the model only (no optimisation, no .sto files)")
    e.set_defaults(fn=cmd_export_osim)
    return p


#: exit status for an error spine_ref did not anticipate (BSD sysexits EX_SOFTWARE)
EXIT_INTERNAL = 70

def _nonneg_float(text):
    """argparse type: a finite number >= 0."""
    import math
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return v


def main(argv=None) -> int:
    """The console script. Bad input → a one-line error naming the parameter/file and exit 2;
    a file system error (disk full, permission) → one line and exit 2; anything unforeseen →
    one line asking for a report and exit 70 (``SPINE_REF_DEBUG=1`` shows the traceback)."""
    import os

    args = build_parser().parse_args(argv)
    from .errors import SpineRefInputError
    try:
        return args.fn(args)
    except SpineRefInputError as exc:
        print(f"spine-ref: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" '{exc.filename}'" if getattr(exc, "filename", None) else ""
        print(f"spine-ref: error: cannot read or write{where}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("spine-ref: interrupted (no partial results folder was left)", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 — the last resort of the face: never a traceback
        if os.environ.get("SPINE_REF_DEBUG"):
            raise
        print(f"spine-ref: internal error ({type(exc).__name__}: {exc}); please report it "
              "with the command line (SPINE_REF_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
