"""Command line: ``spine-ref verify | run | study | reproduce | sweep | golden | oracle | export-osim``.

* ``spine-ref verify`` — run the 33 thesis verification tasks, write VERIFICATION.md and
  verification_report.xlsx (the main job).
* ``spine-ref run`` — one scenario (lordosis case, load, q, b, Gp, Gd): optimum, eigenvalues, delay
  margin, nonlinear delay simulation, plots, JSON/CSV results, and a verdict. Exit status 0 only
  for the verdict "stable" (or with ``--allow-unstable``); the other verdicts exit with their own
  codes (``spine-ref run --help``); 2 is bad input.
* ``spine-ref study`` — the thesis's parameter studies (``spine-ref study --help``), and its
  future-work studies (lateral, flexion, latissimus, stiffness_law; spine_ref/studies/studies_future.py).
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


#: where a partial verify (--only, --candidate) writes when --out is not given: never over the
#: repository's tracked full report (issue 19)
PARTIAL_REPORT_DIR = "results/verify"


def _verify_out(args) -> str:
    """--out as given; else "." for a full run of spine_ref's own tasks and PARTIAL_REPORT_DIR
    for a partial one (--only or --candidate)."""
    if args.out is not None:
        return args.out
    return PARTIAL_REPORT_DIR if (args.only or getattr(args, "candidate", None)) else "."


def cmd_verify(args) -> int:
    from verification_tasks.registry import all_tasks, run_all

    from .harness.taskfiles import resolve_only
    from .harness.report import status_summary, write_report

    only = resolve_only(args.only)   # an unknown id is an error before anything runs or is written
    out = _verify_out(args)
    if getattr(args, "candidate", None):
        return _compare_and_report(args.candidate, only, out, args.markdown, args.xlsx,
                                   allow_missing=getattr(args, "allow_missing", False),
                                   command="spine-ref verify --candidate")
    out = _check_report_destination(out, args.markdown, args.xlsx)
    tasks = all_tasks()
    results = run_all(only=only, candidate=None, progress=_progress)
    md, xl, _ = write_report(results, tasks, out, args.markdown, args.xlsx, candidate="spine_ref")
    bad = [r for r in results if not r.ok and r.status != "not implemented"]
    # the report's own categories (report.status_summary), so console and report say the same
    print(f"{len(results)} tasks: {status_summary(results)}")
    for r in bad:
        print(f"  {r.task_id}: {r.status}: {_why(r)}")   # as the candidate comparison says it
    print(f"wrote {md} and {xl}")
    return 1 if bad else 0


def _check_report_destination(out, markdown, xlsx) -> Path:
    """The report's folder and files are checked before anything runs (spine_ref.pipeline.output)."""
    from .base.files import check_output_dir, check_output_file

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


def _compare_and_report(directory, only, out, markdown, xlsx, *, allow_missing=False,
                        command="spine-ref oracle compare") -> int:
    """Compare a candidate directory (spine_ref.harness.oracle.compare), write the report, print one line
    per task that did not pass and the summary; exit status from oracle.verdict. ``command``:
    the command as the user typed it, up to the directory (the report's title names it)."""
    from verification_tasks.registry import all_tasks

    from .harness import oracle
    from .harness.report import write_report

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
    typed = " ".join([command, str(directory)] + (["--only", *only] if only else [])
                     + (["--allow-missing"] if allow_missing else []))
    md, xl, _ = write_report(results, tasks, out, markdown, xlsx, candidate=name,
                             title="Comparison of a candidate implementation", command=typed)
    for r in results:
        if not r.ok and not (allow_missing and r.status == oracle.NOT_PROVIDED):
            print(f"  {r.task_id}: {r.status}: {_why(r)}")
    for s in stray:
        print(f"  ignored: {s} (not a task_<id>.npz/.mat/.json of a thesis task)")
    if all(r.status == oracle.NOT_PROVIDED for r in results):
        print(f"no candidate task files (task_<id>.npz/.mat/.json) found in {directory}")
    print(line)
    print("by the report's verdicts: " + _verdict_counts(results, allow_missing))
    print(f"wrote {md} and {xl}")
    return status


def _verdict_counts(results, allow_missing=False) -> str:
    """The tasks counted by the verdict words the report uses (issue 29: the console said
    "32 passed, 1 failed" while the report listed other categories)."""
    from collections import Counter

    from .harness import oracle
    n = Counter(r.status for r in results
                if not (allow_missing and r.status == oracle.NOT_PROVIDED))
    return ", ".join(f"{k} {v}" for k, v in sorted(n.items(), key=lambda kv: (-kv[1], kv[0])))


def cmd_golden(args) -> int:
    from .harness import golden
    if args.check:   # issue 29: compare without writing
        ok, lines = golden.check(only=args.only, progress=_progress)
        print("\n".join(lines))
        return 0 if ok else 1
    changes = golden.regenerate(only=args.only, progress=_progress)
    print("\n".join(changes) if changes else "no golden array changed")
    return 0


def cmd_oracle(args) -> int:
    from .harness import oracle
    only = oracle.resolve_only(args.only)
    if args.action == "export":
        return _export(oracle, args.directory, only)
    out = args.out
    if out is None:   # beside what was compared (issue 29: it went into the current folder)
        d = Path(args.directory)
        out = d.parent if d.name == "outputs" and str(d.parent) else d
    return _compare_and_report(args.directory, only, out, "ORACLE_COMPARISON.md",
                               "oracle_comparison.xlsx", allow_missing=args.allow_missing)


def _export(oracle, directory, only) -> int:
    """``oracle export DIR``: built in a temporary sibling and renamed onto DIR when complete, so
    a Ctrl-C (or a failure) leaves no half-written folder (issue 29, item 3: 196 files without
    schema.json were left, and the message said none was). A DIR that already holds files other
    than an earlier export's is written in place, as before; interrupted, the message says how
    many files were written there and that the export is incomplete."""
    from .base.files import atomic_folder, check_output_dir
    d = check_output_dir(directory, "directory")
    foreign = d.is_dir() and any(d.iterdir()) and not (d / "manifest.json").is_file()
    if foreign:
        before = {p for p in d.rglob("*") if p.is_file()}
        try:
            oracle.export(d, only=only, progress=_progress)
        except KeyboardInterrupt:
            n = sum(1 for p in d.rglob("*") if p.is_file() and p not in before)
            print(f"spine-ref: interrupted: {d} was not empty, so the export was written in "
                  f"place: {n} new files of an incomplete export are there (no complete "
                  "schema.json/manifest.json); export again, or remove them", file=sys.stderr)
            return 130
    else:
        try:
            with atomic_folder(d) as tmp:
                oracle.export(tmp, only=only, progress=_progress)
        except KeyboardInterrupt:
            print(f"spine-ref: interrupted: nothing was written to {d} (the partial export in "
                  "its temporary sibling was removed)", file=sys.stderr)
            return 130
    print(f"wrote inputs, outputs and schema.json to {d}")
    return 0


def cmd_run(args) -> int:
    from .pipeline.output import check_output_dir, write_results
    from .pipeline.spine_main import STABLE, Scenario, exit_code, run_scenario

    check_output_dir(args.out)
    if args.scenario:   # a whole Scenario (future-work fields too: loads, posture, exclude, …)
        import json

        from .base.errors import SpineRefInputError
        from .base.file_limits import read_json
        try:
            d = read_json(args.scenario, what="scenario file")   # size limit, nesting depth
        except SpineRefInputError:
            raise
        except (OSError, ValueError) as exc:
            raise SpineRefInputError(f"cannot read {args.scenario}: {exc}",
                                     parameter="--scenario") from None
        given = _run_options_given(args)
        if given:   # issue 29: they were silently ignored; refused rather than half-applied
            raise SpineRefInputError(
                f"{', '.join(given)} cannot be combined with --scenario (the file sets every "
                "field): put the values in the file, or drop --scenario", parameter="--scenario")
        sc = Scenario.from_dict(d.get("scenario", d) if isinstance(d, dict) else d)
    else:
        _fill_run_defaults(args)
        load = args.load if args.load is not None else (None if args.forcefile else 200.0)
        sc = Scenario(case=args.case, load_N=load, q=args.q, b=args.b, Gp=args.Gp, Gd=args.Gd,
                      n_starts=args.starts, seed=args.seed, t_end=args.time,
                      simulate=not args.no_simulation, spread=not args.no_spread,
                      readings=args.readings, solver=args.solver,
                      musclefile=args.musclefile, forcefile=args.forcefile)
    for w in sc.warnings:
        print(f"spine-ref: warning: {w}", file=sys.stderr)
    res = run_scenario(sc, progress=_progress)
    # same inputs (every field is in the hash) → same folder: replaced, and said so
    earlier = (Path(args.out) / sc.folder_name).is_dir()
    folder = write_results(res, args.out, plots=not args.no_plots)
    print(res.summary())
    print(f"results in {folder}" + (" (replaced the earlier results of the same inputs)"
                                    if earlier else ""))
    if res.verdict == STABLE or args.allow_unstable:
        return 0
    return exit_code(res.verdict)


#: `run`'s options that set a Scenario field, with their defaults: their parser default is None
#: (False for the flags), so "given" means typed, even when typed equal to the default
RUN_DEFAULTS = {"case": "normal_58.1", "load": None, "q": 20.0, "b": 2.0, "Gp": 10.0,
                "Gd": 0.0, "starts": 5, "seed": 0, "time": 5.0, "no_simulation": False,
                "no_spread": False, "readings": "spec", "musclefile": None, "forcefile": None,
                "solver": "slsqp"}


def _run_options_given(args) -> list[str]:
    """The scenario options of `run` the user typed (as they are spelt on the command line)."""
    return [f"--{k.replace('_', '-')}" for k in RUN_DEFAULTS
            if getattr(args, k) not in (None, False)]


def _fill_run_defaults(args) -> None:
    for k, v in RUN_DEFAULTS.items():
        if getattr(args, k) is None:
            setattr(args, k, v)


def cmd_study(args) -> int:
    from .base.files import check_output_dir
    from .studies.study_runner import run_study

    check_output_dir(args.out)
    folder = run_study(args.name, args.out, n_starts=args.starts, simulate=args.simulate,
                       progress=_progress, readings=args.readings)
    print(f"study results in {folder} (one verdict per scenario in the CSV)")
    return 0


def _exit_codes_help() -> str:
    from .pipeline.spine_main import VERDICTS
    return "verdicts and exit status:\n" + "\n".join(
        f"  {code:<24} {c:>2}  {what}" for code, (what, c) in
        sorted(VERDICTS.items(), key=lambda kv: kv[1][1])) + (
        "\n  (bad input)               2  the error names the parameter, file, sheet or row\n"
        "--allow-unstable exits 0 for every verdict (the verdict is still printed and in "
        "results.json).")


#: what each study does; its time is stated from a measurement (spine_ref/data/study_times.json,
#: written by tools/study_times.py), never typed
STUDY_HELP = """studies (docs/model.md §11; results in OUT/study_NAME/: a CSV, summary.json, plots):
  stiffness  q ∈ {{0.9, 1, 2, 4, 5, 10, 15, 20, 25, 30, 35, 40}} with 200 N at T4, Gp 10, Gd 0,
             b 2, normal lordosis → metabolic power and muscle force per q (stiffness.csv, a
             verdict per scenario), and q_critical (12 optimisations + the q_critical search;
             {stiffness})
  lordosis   the five lordosis cases unloaded and with 200 N, q 20 → power per case, right-side
             activations, power share per muscle group, left/right asymmetry (lordosis.csv);
             q_critical for 32.1°, 58.1°, 84.1° with 200 N (10 optimisations + 3 searches;
             {lordosis}; --simulate adds the D(t) simulations of 32.1°, 58.1°, 84.1°)
  qcritical  q_critical of the normal case with 200 N (qcritical.csv: every q the search tried
             and whether it has a stable optimum; {qcritical})
  the thesis's future work (spine_ref/studies/studies_future.py; findings in docs/future_work.md;
  NAME.csv, a verdict per run):
  lateral    the 200 N load moved right by 0–0.2 m ({lateral})
  flexion    0–40° flexion with 200 N ({flexion})
  latissimus every case with and without latissimus dorsi ({latissimus})
  stiffness_law
             constant vs series (activation-dependent) q over the stiffness study's q
             ({stiffness_law})
{times}
q_critical is the smallest q with a stable optimum; with the discs of docs/model.md §6 it is 0
(the discs alone stabilise; ASSUMPTIONS.md A-11.2). The study exits 0 when it completed; each scenario's
verdict is a column of the CSV."""

#: the study times' file (tools/study_times.py)
STUDY_TIMES = Path(__file__).resolve().parent / "data" / "study_times.json"


def _study_help() -> str:
    """:data:`STUDY_HELP` with each study's measured time (or "time not measured")."""
    import json
    try:
        times = json.loads(STUDY_TIMES.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        times = {}

    def t(name):
        m = times.get(name)
        return "time not measured" if not m else f"≈ {_duration(m['cpu_s'])} of computing"
    names = ("stiffness", "lordosis", "qcritical", "lateral", "flexion", "latissimus",
             "stiffness_law")
    ms = [times[n] for n in names if n in times]
    how = ""
    if ms:
        ratio = [m["wall_s"] / m["cpu_s"] for m in ms if m["cpu_s"] > 0]
        load = [m["load_average"] for m in ms]
        how = (f"Times: CPU time with the defaults (--starts 5, no --simulate), measured "
               f"{max(m['date'] for m in ms)} on a {ms[0]['machine']} machine by "
               "tools/study_times.py. A study runs in one process, so on an idle machine its "
               "wall time is about its CPU time; on a busy one it is longer (there, at load "
               f"average {min(load):.0f}–{max(load):.0f}, {min(ratio):.0f}–{max(ratio):.0f} "
               "times longer). Fewer --starts are faster.")
    import textwrap
    return STUDY_HELP.format(times=textwrap.fill(how, 96, break_on_hyphens=False),
                             **{n: t(n) for n in names})


def _duration(s: float) -> str:
    """A measured duration in words: '4 s', '50 s', '3 min'."""
    return f"{s:.0f} s" if s < 90 else f"{s / 60:.0f} min"


def _starts(text: str) -> int:
    from .pipeline.spine_main import MAX_STARTS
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
    from .studies.export_osim import export_scenario
    from .pipeline.spine_main import Scenario

    sc = Scenario(case=args.case, load_N=args.load, q=args.q, b=args.b, Gp=args.Gp, Gd=args.Gd,
                  n_starts=args.starts, seed=args.seed, readings=args.readings)
    files, opt = export_scenario(args.path, sc, optimise=not args.no_activations,
                                 progress=_progress, stiffness=args.stiffness)
    print(f"wrote {files.osim}")
    for f in (files.controls, files.states):
        if f is not None:
            print(f"wrote {f}")
    if opt is not None and not opt.success:
        print(f"no optimum ({opt.status}): exported without activations")
        return 2
    return 0


def cmd_reproduce(args) -> int:
    from .studies.reproduce import reproduce
    out = args.out if args.out is not None else f"results/reproduction/{args.readings}"
    doc = reproduce(args.readings, out, n_proc=args.jobs, use_cache=not args.no_cache,
                    compute=not args.report_only, progress=_progress)
    s = doc["summary"]
    print(f"readings {args.readings}: {s['numbers_within']} of {s['numbers']} published numbers "
          f"within tolerance, {s['qualitative_hold']} of {s['qualitative']} qualitative claims hold "
          f"({doc['elapsed_s']:.0f} s); report in {out}/REPRODUCTION.md")
    if s.get("not_computed"):
        print(f"{s['not_computed']} entries not computed: their results are not in the cache "
              "(run without --report-only to compute them)")
    return 0
def cmd_validate(args) -> int:
    from .studies.validate import write_validation
    path = write_validation(args.out, progress=_progress)
    print(f"validation against in-vivo measurements written to {path} (+ validation.png)")
    return 0


def cmd_sweep(args) -> int:
    from .base.errors import SpineRefInputError
    from .studies.executor import make_executor
    from .studies.sweep import analyse, load_spec, run_sweep, write_outputs
    from .studies.sweepstore import export_rows

    spec = load_spec(args.spec)
    store = args.store or str(Path(args.out) / f"{spec.name}.sqlite")
    if args.prefix is not None and not args.analyse_only:
        raise SpineRefInputError("--prefix analyses stored rows: give --analyse-only too",
                                 parameter="--prefix")
    if args.analyse_only:
        return _sweep_analyse_only(spec, store, args)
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


def _sweep_analyse_only(spec, store, args) -> int:
    """``spine-ref sweep --analyse-only [--prefix N|largest]``: the indices from the store."""
    from .base.errors import SpineRefInputError
    from .studies.sweep import analyse, run_from_store, write_outputs
    from .studies.sweepstore import export_rows

    prefix = args.prefix
    if prefix not in (None, "largest"):
        try:
            prefix = int(prefix)
        except ValueError:
            raise SpineRefInputError(f"must be a whole number or 'largest', got {prefix!r}",
                                     parameter="--prefix") from None
    run = run_from_store(spec, store, prefix=prefix)
    spec = run.spec
    out = Path(args.out) / spec.name
    analyse(run)
    write_outputs(run, out, plots=not args.no_plots)
    if args.export:
        export_rows([run.rows[k] for k in dict.fromkeys(run.keys)], args.export)
    print(f"sweep {spec.name}: {len(run.keys)} design points ({len(set(run.keys))} distinct) "
          f"from the store {store} (code version {run.version}), none computed; results in {out}")
    return 0


_VERBOSE_HELP = ("show third-party log lines (OpenSim's [info]) and keep OpenSim's log in "
                 "opensim.log of the --out folder (default: warnings only, no log file)")


def _opensim_log_to_out(fn):
    """The command ``fn`` with OpenSim's log as ``--verbose`` asks (spine_ref.base.opensim_log)."""
    def run(args):
        if not getattr(args, "verbose", False):
            return fn(args)
        from .base import opensim_log
        out = _verify_out(args) if args.command == "verify" else args.out
        with opensim_log.verbose(out):
            return fn(args)
    return run


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error plus a hint (not its six-line usage block)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class _Version(argparse.Action):
    """``--version``: the package version and, in a git checkout, the commit (computed only when
    asked, so start-up does not pay for git)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print the version (and the git commit of a checkout) and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit(0)


def version_text() -> str:
    """``spine-ref 0.1.0 (commit abc1234[, modified])`` — the commit where the package runs from a
    git checkout, "(not a git checkout)" otherwise."""
    import subprocess

    from . import __version__
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return f"spine-ref {__version__} (not a git checkout)"
    try:
        git = ["git", "-C", str(root)]
        commit = subprocess.run([*git, "rev-parse", "--short=12", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return f"spine-ref {__version__} (git commit unknown)"
    return f"spine-ref {__version__} (commit {commit}{', modified' if dirty else ''})"


_READINGS_HELP = ("named reading set of the OPEN points (spine_ref.model.readings.READING_SETS: spec, "
                  "thesis; default spec)")
_ONLY_HELP = "only these task ids, e.g. 4.1 9.3a (default: all 33)"


def _add_gains(x, *, optimisation_only=False, given_only=False):
    what = " of the optimisation" if optimisation_only else ""
    d = (lambda v: None) if given_only else (lambda v: v)   # run: None = not given
    x.add_argument("--q", type=float, default=d(20.0),
                   help=f"short-range stiffness gain q{what} (default 20)")
    x.add_argument("--b", type=float, default=d(2.0), help=f"damping gain b{what} (default 2)")
    x.add_argument("--Gp", type=float, default=d(10.0),
                   help=f"reflex position gain Gp{what} (default 10)")
    x.add_argument("--Gd", type=float, default=d(0.0),
                   help=f"reflex velocity gain Gd{what} (default 0)")


def _add_case(x, default="normal_58.1"):
    x.add_argument("--case", default=default,
                   help="lordosis case (hypolordosis_10, hypolordosis_32.1, normal_58.1, "
                        "hyperlordosis_84.1, hyperlordosis_89) or total lordosis in degrees, "
                        "e.g. 32.1 (default normal_58.1)")


def _add_verify_parser(sub) -> None:
    v = sub.add_parser("verify", help="run the 33 verification tasks and write the report")
    v.add_argument("--out", default=None,
                   help="folder for VERIFICATION.md, the .xlsx and the run information "
                        "VERIFICATION.run.json (default: . for a full run; "
                        f"{PARTIAL_REPORT_DIR} for a partial one, --only or --candidate, so it "
                        "never replaces the repository's full report)")
    v.add_argument("--markdown", default="VERIFICATION.md",
                   help="name of the Markdown report in --out (default VERIFICATION.md)")
    v.add_argument("--xlsx", default="verification_report.xlsx",
                   help="name of the Excel report in --out (default verification_report.xlsx)")
    v.add_argument("--only", nargs="+", metavar="TASK",
                   help="only these task ids, e.g. 4.1 9.3a (default: all 33; a partial report "
                        f"is written to {PARTIAL_REPORT_DIR} unless --out is given)")
    v.add_argument("--candidate", metavar="DIR",
                   help="check another implementation's exported outputs instead of spine_ref's "
                        f"(default: none, spine_ref itself; the report is written to "
                        f"{PARTIAL_REPORT_DIR} unless --out is given)")
    v.add_argument("--allow-missing", action="store_true",
                   help="(with --candidate) a partial candidate: tasks without files are reported "
                        "'not provided' and do not make the exit status non-zero")
    v.add_argument("--verbose", action="store_true", help=_VERBOSE_HELP)
    v.set_defaults(fn=_opensim_log_to_out(cmd_verify))


def _add_run_parser(sub) -> None:
    r = sub.add_parser("run", help="run one scenario", epilog=_exit_codes_help(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_case(r, default=None)     # run: None = not given (RUN_DEFAULTS; refused with --scenario)
    r.add_argument("--load", type=float, default=None,
                   help="load at T4, N (default 200; with --forcefile: every load's magnitude, "
                        "default the sheet's)")
    _add_gains(r, given_only=True)
    r.add_argument("--starts", type=_starts, default=None, help=_STARTS_HELP)
    r.add_argument("--seed", type=int, default=None,
                   help="seed of the optimiser's random starts (default 0: the same starts, the "
                        "same result, every run)")
    r.add_argument("--time", type=float, default=None, help="simulated time, s (default 5)")
    r.add_argument("--solver", choices=("slsqp", "sqp"), default=None,
                   help="optimiser: slsqp (scipy's SLSQP, default) or sqp (the project's SQP "
                        "on the QP solver DAQP; docs/optimisation.md)")
    r.add_argument("--no-simulation", action="store_true",
                   help="skip the nonlinear delay simulation D(t): optimum, eigenvalues and "
                        "delay margin only (much faster; the verdict says D(t) was not "
                        "simulated, the folder name ends in _nosim)")
    r.add_argument("--no-spread", action="store_true",
                   help="skip the delay margins of the other starts that reach the optimum's "
                        "power (results.json optimum_spread; one delay margin per such start)")
    r.add_argument("--readings", default=None, metavar="NAME", help=_READINGS_HELP)
    r.add_argument("--musclefile", metavar="X.xlsx",
                   help="your muscle anatomy spreadsheet (sheets 'paths' and 'coordinates', "
                        "metres; default the shipped musclefile_Cholewicki.xlsx)")
    r.add_argument("--forcefile", metavar="Y.xlsx",
                   help="your load spreadsheet (LoadLift layout; default the thesis's load of "
                        "the readings)")
    r.add_argument("--scenario", metavar="FILE",
                   help="a scenario as JSON (Scenario.to_dict(), or a results.json): every field, "
                        "including loads, posture, exclude and stiffness_law; the options above "
                        "are then refused (default: none, the options above)")
    r.add_argument("--no-plots", action="store_true",
                   help="write the JSON and CSV files only (no PNG figures; faster)")
    r.add_argument("--allow-unstable", action="store_true",
                   help="exit 0 whatever the verdict")
    r.add_argument("--out", default="results",
                   help="parent folder of the results folder <label>_<hash> (default results)")
    r.set_defaults(fn=cmd_run)


def _add_study_parser(sub) -> None:
    s = sub.add_parser("study", help="run one of the thesis's studies (spine-ref study --help: "
                       "what each computes and how long it takes)",
                       description=_study_help(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    from .studies.studies_future import FUTURE_STUDIES
    s.add_argument("name", choices=["stiffness", "lordosis", "qcritical", *FUTURE_STUDIES],
                   help="which study (see above)")
    s.add_argument("--out", default="results", help="parent folder of study_NAME (default results)")
    s.add_argument("--starts", type=_starts, default=5, help=_STARTS_HELP)
    s.add_argument("--simulate", action="store_true",
                   help="(lordosis) also run the nonlinear delay simulations of 32.1°, 58.1°, "
                        "84.1°")
    s.add_argument("--readings", default="spec", metavar="NAME", help=_READINGS_HELP)
    s.set_defaults(fn=cmd_study)


def _add_reproduce_parser(sub) -> None:
    rp = sub.add_parser("reproduce", help="recompute the thesis's published results and compare")
    rp.add_argument("--readings", default="spec", metavar="NAME", help=_READINGS_HELP)
    rp.add_argument("--out", default=None,
                    help="folder for REPRODUCTION.md, reproduction.json, figures and the cache "
                         "(default results/reproduction/<readings>, so sets never overwrite "
                         "each other)")
    rp.add_argument("--jobs", type=_positive_int, default=2, help="worker processes (default 2)")
    rp.add_argument("--no-cache", action="store_true",
                    help="recompute everything (default: reuse the cache in --out)")
    rp.add_argument("--report-only", action="store_true",
                    help="write the report from the cache only (missing results: not computed)")
    rp.set_defaults(fn=cmd_reproduce)


def _add_validate_parser(sub) -> None:
    va = sub.add_parser("validate", help="compare the model with published in-vivo measurements: "
                        "VALIDATION.md + validation.png (about 4 minutes)")
    va.add_argument("--out", default=".", help="folder for VALIDATION.md, validation.png and "
                    "VALIDATION.run.json (default: the current folder)")
    va.set_defaults(fn=cmd_validate)


def _add_sweep_parser(sub) -> None:
    w = sub.add_parser("sweep", help="a sensitivity sweep from a TOML spec (spine_ref/studies/sweep.py)")
    w.add_argument("spec", help="sweep spec (TOML; format in docs/sweeps.md) or the name of a "
                   "shipped example (thesis_morris, …)")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running Dask scheduler (default: a local cluster)")
    w.add_argument("--workers", type=_positive_int,
                   help="local worker processes (default: the cores)")
    w.add_argument("--serial", action="store_true", help="run in this process (no Dask)")
    w.add_argument("--store", help="results store (default OUT/<name>.sqlite)")
    w.add_argument("--out", default="sweeps", help="parent folder of the outputs (default sweeps)")
    w.add_argument("--export", metavar="FILE.csv", help="also export the rows (.csv; .parquet "
                   "needs pyarrow; default: no export)")
    w.add_argument("--no-plots", action="store_true", help="no PNG figures of the indices")
    w.add_argument("--analyse-only", action="store_true",
                   help="compute nothing: the indices of the design from the rows already in the "
                        "store (matched by definition, whatever code version stored them)")
    w.add_argument("--prefix", metavar="N|largest",
                   help="with --analyse-only, a Sobol design's first N base samples (a power of "
                        "2: the complete design of N), or the largest complete one; outputs in "
                        "OUT/<name>.n<N> (default: the whole design)")
    w.set_defaults(fn=cmd_sweep)



def _add_golden_parser(sub) -> None:
    g = sub.add_parser("golden", help="check the golden arrays against a fresh computation "
                       "(--check), or regenerate them (prints what changed)")
    gm = g.add_mutually_exclusive_group(required=True)
    gm.add_argument("--regenerate", action="store_true",
                    help="rewrite golden/*.npz from the current code (a deliberate act)")
    gm.add_argument("--check", action="store_true",
                    help="write nothing: compare a fresh computation with the goldens by each "
                         "array's stated check (path-dependent arrays by what is unique about "
                         "them) and list the arrays that differ; exit 1 if any is beyond its check")
    g.add_argument("--only", nargs="+", metavar="TASK",
                   help="only these tasks' arrays (default: all)")
    g.set_defaults(fn=cmd_golden)


def _add_oracle_parser(sub) -> None:
    o = sub.add_parser("oracle", help="export reference inputs/outputs, or compare a candidate",
                       description="spine_ref as an oracle for another implementation "
                                   "(docs/oracle.md): 'export DIR' writes the inputs and "
                                   "spine_ref's outputs of every task; 'compare DIR' checks a "
                                   "candidate's outputs against the task's references.")
    osub = o.add_subparsers(dest="action", required=True, metavar="ACTION")
    oe = osub.add_parser("export", help="write every task's inputs and spine_ref's outputs",
                         description="Write DIR/inputs (parameters, spreadsheets, each task's "
                                     "inputs), DIR/outputs (spine_ref's outputs per task as .npz, "
                                     ".mat v5 and .json), schema.json and a README (docs/oracle.md)"
                                     ". A candidate reads DIR/inputs and writes task_<id> files.")
    oe.add_argument("directory", metavar="DIR",
                    help="folder to write (created; an earlier export there is replaced)")
    oe.add_argument("--only", nargs="+", metavar="TASK", help=_ONLY_HELP)
    oc = osub.add_parser("compare", help="check a candidate's task files",
                         description="Run each task's reference checks on the candidate's "
                                     "task_<id>.npz/.mat/.json files in DIR and write "
                                     "ORACLE_COMPARISON.md and oracle_comparison.xlsx to --out.")
    oc.add_argument("directory", metavar="DIR",
                    help="the candidate's folder of task_<id>.npz/.mat/.json files")
    oc.add_argument("--only", nargs="+", metavar="TASK", help=_ONLY_HELP)
    oc.add_argument("--out", default=None,
                    help="folder for ORACLE_COMPARISON.md and oracle_comparison.xlsx (default: "
                         "the folder holding the candidate's outputs/, or DIR itself — never "
                         "silently the current folder)")
    oc.add_argument("--allow-missing", action="store_true",
                    help="a partial candidate: tasks without files are 'not provided' and do not "
                         "fail the run (the report says so)")
    oc.add_argument("--verbose", action="store_true", help=_VERBOSE_HELP)
    o.set_defaults(fn=_opensim_log_to_out(cmd_oracle))


def _add_export_osim_parser(sub) -> None:
    e = sub.add_parser("export-osim", help="write the scenario's model as an OpenSim .osim file "
                       "(+ its optimal activations as controls/states .sto)")
    e.add_argument("path", metavar="PATH", help="output file, must end in .osim")
    _add_case(e)
    e.add_argument("--readings", default="spec", metavar="NAME",
                   help=_READINGS_HELP + "; its load kind and point are exported")
    e.add_argument("--load", type=_nonneg_float, default=200.0, metavar="N",
                   help="load magnitude, N (default 200)")
    _add_gains(e, optimisation_only=True)
    e.add_argument("--starts", type=_starts, default=5, help=_STARTS_HELP)
    e.add_argument("--seed", type=int, default=0,
                   help="seed of the optimiser's random starts (default 0)")
    e.add_argument("--no-activations", action="store_true",
                   help="export the model only (no optimisation, no .sto files, no muscle "
                        "stiffness or damping)")
    e.add_argument("--stiffness", choices=["reflex", "intrinsic", "none"], default=None,
                   help="the muscles' stiffness and damping at the optimum, exported as one "
                        "ExpressionBasedPathForce per muscle along its path (docs/opensim.md): "
                        "reflex = Bergmark's q, b plus the reflex's Gp, Gd at zero delay (the "
                        "port's Ji + Jd); intrinsic = q, b alone (Ji); none = constant-tension "
                        "actuators only. Default: what the optimisation's stability constraint "
                        "counts at τ = 0 — reflex under the spec readings, intrinsic under a "
                        "reading whose stability_at_zero_delay is Ji")
    e.set_defaults(fn=cmd_export_osim)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="spine-ref", description=__doc__,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_verify_parser(sub)
    _add_run_parser(sub)
    _add_study_parser(sub)
    _add_reproduce_parser(sub)
    _add_validate_parser(sub)
    _add_sweep_parser(sub)
    _add_golden_parser(sub)
    _add_oracle_parser(sub)
    _add_export_osim_parser(sub)
    return p


#: exit status for an error spine_ref did not anticipate (BSD sysexits EX_SOFTWARE)
EXIT_INTERNAL = 70

def _positive_int(text):
    """argparse type: an integer >= 1 (issue 29: `--jobs 0`, `--workers 0` were accepted)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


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


#: Scenario / Readings field → the option that sets it (errors name what the user typed)
FIELD_OPTIONS = {"load_N": "--load", "t_end": "--time", "n_starts": "--starts", "seed": "--seed",
                 "case": "--case", "q": "--q", "b": "--b", "Gp": "--Gp", "Gd": "--Gd",
                 "readings": "--readings", "musclefile": "--musclefile",
                 "forcefile": "--forcefile", "simulate": "--no-simulation",
                 "spread": "--no-spread", "solver": "--solver"}
#: the fields each command sets from its options (an error on another field is not the user's
#: option: e.g. a case name in the published table that `reproduce` reads)
COMMAND_FIELDS = {"run": set(FIELD_OPTIONS),
                  "export-osim": {"load_N", "q", "b", "Gp", "Gd", "n_starts", "seed", "case",
                                  "readings"},
                  "study": {"n_starts", "readings"}, "reproduce": {"readings"}}
#: positional arguments by the name their errors use
POSITIONALS = {"PATH": "PATH", "directory": "DIR", "name": "NAME"}


def in_users_words(exc, args) -> str:
    """The message of a :class:`~spine_ref.base.errors.SpineRefInputError` with the parameter named as
    the user gave it: the option (``--load``, not ``load_N``), the positional argument, or — for
    ``run --scenario FILE`` — the field of that file."""
    import re

    text, par = str(exc), exc.parameter
    if par is None:
        return text
    head = f"parameter '{par}'"
    scenario = getattr(args, "scenario", None)
    if scenario and exc.file is None and par in FIELD_OPTIONS:   # the user's JSON names fields
        return text.replace(head, f"file '{scenario}', field '{par}'", 1)
    if par.startswith("--"):
        name = f"option {par}"
    elif par in COMMAND_FIELDS.get(args.command, ()):
        name = f"option {FIELD_OPTIONS[par]}"
        body = text.split(head, 1)[1] if head in text else ""
        if "_" in par:   # a distinctive field name inside the message: the option too
            body = re.sub(rf"\|{par}\||\b{par}\b", FIELD_OPTIONS[par], body)
        return text.split(head, 1)[0] + name + body
    elif par in POSITIONALS:
        name = f"argument {POSITIONALS[par]}"
    else:
        return text
    return text.replace(head, name, 1)


def main(argv=None) -> int:
    """The console script. Bad input → a one-line error naming the parameter/file and exit 2;
    a file system error (disk full, permission) → one line and exit 2; anything unforeseen →
    one line asking for a report and exit 70 (``SPINE_REF_DEBUG=1`` shows the traceback)."""
    import os

    args = build_parser().parse_args(argv)
    from .base.errors import SpineRefInputError
    try:
        return args.fn(args)
    except SpineRefInputError as exc:
        print(f"spine-ref: error: {in_users_words(exc, args)}", file=sys.stderr)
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
