"""Mutation testing of spine_ref's numerical modules (issue 13): a curated list of realistic
porter bugs (``mutants.py``) and a runner (``runner.py``, ``python -m tools.mutation``) that
applies each in a temporary copy of the repository, runs the 33 verification tasks alone and
then the unit tests, and writes ``docs/mutation.md`` and ``verification_tasks/mutation_summary.json``."""
