"""A representative run that records every file it opens (run as a script by tests/test_standalone.py).

    python tests/standalone_probe.py OUT_JSON WORKDIR

In a fresh interpreter: a ``sys.addaudithook`` on the "open" event (raised by ``open``/``io.open``
and ``os.open``) is installed *before* spine_ref is imported, then the run imports the package,
verifies a few tasks through the CLI (report included), exports the oracle for a few tasks and
compares that export as a candidate. Every path opened (resolved, absolute) goes to OUT_JSON,
with the interpreter's own locations, so the test can judge them. WORKDIR is the current folder
of the run and receives the report and the export.
"""
from __future__ import annotations

import json
import os
import sys
import sysconfig

OPENED: set[str] = set()


def _hook(event, args):
    if event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
        p = os.fsdecode(args[0])
        OPENED.add(os.path.abspath(p))


#: the tasks of the representative run: data import and its published tables (1.1, 2.x), the
#: verification inputs and golden shapes (4.1, 6.1 via the oracle), the text paths and OpenSim
#: (7.1), the load file (8.1)
VERIFY_TASKS = ["1.1", "2.1", "2.2", "2.3", "2.4", "2.5", "4.1", "6.1", "7.1", "8.1"]
ORACLE_TASKS = ["4.1", "6.1", "7.1", "8.1"]


def main(out_json: str, workdir: str) -> int:
    sys.addaudithook(_hook)
    os.chdir(workdir)
    from spine_ref.cli import main as cli

    status = [cli(["verify", "--only", *VERIFY_TASKS, "--out", "report"]),
              cli(["oracle", "export", "export", "--only", *ORACLE_TASKS]),
              cli(["oracle", "compare", "export/outputs", "--only", *ORACLE_TASKS,
                   "--out", "compare"])]
    import spine_ref
    import verification_tasks
    info = {"status": status, "opened": sorted(OPENED),
            "spine_ref": spine_ref.__file__, "verification_tasks": verification_tasks.__file__,
            "prefixes": sorted({sys.prefix, sys.base_prefix, sys.exec_prefix,
                                sys.base_exec_prefix}),
            "paths": sorted({v for k, v in sysconfig.get_paths().items()})}
    with open(out_json, "w", encoding="utf-8") as fh:
        json.dump(info, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
