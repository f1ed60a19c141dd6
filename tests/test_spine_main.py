"""Outcomes of one scenario end to end (spine_ref.pipeline.spine_main, docs/model.md §8–§11; task group 12).

``run_scenario`` reports solver trouble as a status, never raises: an equilibrium no activation
can hold (huge load), no stable activation pattern (no muscle stiffness, no reflex), and the
thesis scenario (docs/model.md §11). Bad Scenario fields raise SpineRefInputError naming the parameter.
``write_results`` writes results.json, activations.csv, eigenvalues.csv, D_t.csv and the plots;
the CLI ``spine-ref run`` prints the summary and returns 0.

Runs are cached per module (fixtures) and kept short: simulate=False except one 0.5 s run.
"""
import csv
import json
import math

import numpy as np
import pytest

from spine_ref.base.errors import SpineRefInputError
from spine_ref.model.model import build_model
from spine_ref.model.model_parameters import lordosis_case
from spine_ref.analysis.optimize import (FMINCON_DEFAULTS, STATUS_INFEASIBLE_EQUILIBRIUM, STATUS_NO_STABLE,
                                STATUS_OPTIMAL)
from spine_ref.pipeline.spine_main import Scenario, run_scenario, write_results
from spine_ref.physics.spineacc import constraints

pytestmark = [pytest.mark.task_12]

EPS = np.finfo(float).eps
CTOL = FMINCON_DEFAULTS["ConstraintTolerance"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def thesis():
    return run_scenario(Scenario(simulate=False))


@pytest.fixture(scope="module")
def thesis_sim():
    return run_scenario(Scenario(t_end=0.5))


@pytest.fixture(scope="module")
def infeasible():
    return run_scenario(Scenario(load_N=1e5, simulate=False))


@pytest.fixture(scope="module")
def no_stiffness():
    # no muscle stiffness or damping and no reflex: the muscles add only their geometric
    # (tension) stiffness; 2 starts keep it short (5 starts take ≈ 9 s and end the same way)
    return run_scenario(Scenario(q=0.0, b=0.0, Gp=0.0, n_starts=2, simulate=False))


# ------------------------------------------------------------------------------ outcomes
def test_infeasible_equilibrium_is_reported(infeasible):
    r = infeasible
    assert r.status == "no optimum: infeasible equilibrium"
    assert not r.ok
    assert r.optimization.status == STATUS_INFEASIBLE_EQUILIBRIUM
    assert r.optimization.starts == ()          # the LP pre-check stops it before any start
    assert r.optimization.alpha is None and r.eigenvalues is None and r.delay is None
    assert any("HiGHS" in m for m in r.messages)
    # independent proof of infeasibility: with α ∈ [0, 1], row i of Aeq·α lies in
    # [Σ_j min(Aeq_ij, 0), Σ_j max(Aeq_ij, 0)]; some beq_i must fall outside that interval
    c = constraints(build_model(lordosis_case("normal_58.1"), load_N=1e5), 20.0, 2.0)
    lo = np.minimum(c.Aeq, 0).sum(axis=1)
    hi = np.maximum(c.Aeq, 0).sum(axis=1)
    assert np.any((c.beq < lo) | (c.beq > hi))
    # and at the thesis load the same bound does not exclude an equilibrium
    c2 = constraints(build_model(lordosis_case("normal_58.1"), load_N=200.0), 20.0, 2.0)
    assert np.all((c2.beq >= np.minimum(c2.Aeq, 0).sum(1)) & (c2.beq <= np.maximum(c2.Aeq, 0).sum(1)))


def test_no_stable_solution_is_reported(no_stiffness):
    r = no_stiffness
    o = r.optimization
    assert r.status == "no optimum: " + STATUS_NO_STABLE
    assert o.status == STATUS_NO_STABLE and not o.success and o.alpha is None
    assert o.precheck["feasible"] is True       # the equilibrium alone is feasible
    assert r.delay is None and r.simulation is None
    # since issue 20 phase one answers first (spine_ref.analysis.phase_one): no power start is run, the
    # certificate of its starts (the equilibrium LP's point + the 2 seeded starts) is reported
    cert = o.precheck["phase_one"]
    assert o.starts == () and cert["stable"] is False and len(cert["starts"]) == 3
    # recomputed independently of the solver: every end point is unstable, and the certificate's
    # point is the least unstable of them, where the equilibrium holds
    for label, mre, res_s, _, _ in cert["starts"]:
        assert mre > -o.margin + CTOL, label
    a = np.asarray(cert["alpha"])
    lam = np.linalg.eigvals(r.problem.jacobian(a))
    assert math.isclose(lam.real.max(), cert["min_abscissa"], rel_tol=1e-9)
    assert cert["min_abscissa"] == min(s[1] for s in cert["starts"] if s[2] <= CTOL)
    assert np.max(np.abs(r.problem.Aeq @ a - r.problem.beq) / np.max(np.abs(r.problem.Aeq), 1)) <= CTOL
    assert f"{cert['min_abscissa']:.6g}" in o.reason


def test_no_muscle_stiffness_but_reflex_is_stable_with_too_short_delay_margin():
    """q = 0, b = 0 alone does not fail the optimisation: the position reflex (Gp = 10) acts as
    a stiffness at τ = 0. The delay margin is then far below the 60 ms reflex limit, which is a
    reported note (status stays "ok"), not an error. One seeded start suffices to show it (an
    optimal, stable point exists)."""
    r = run_scenario(Scenario(q=0.0, b=0.0, simulate=False, n_starts=1))
    assert r.status == "ok" and r.optimization.status == STATUS_OPTIMAL
    assert np.linalg.eigvals(r.problem.jacobian(r.optimization.alpha)).real.max() < 0
    assert r.delay.tau_m < 0.06 and r.delay.below_reflex_limit
    assert any("< 0.06 s" in m for m in r.messages)
    assert "below the 60 ms reflex limit" in r.summary()


def test_thesis_scenario_ok(thesis):
    r = thesis
    assert r.status == "ok" and r.ok
    o = r.optimization
    assert o.status == STATUS_OPTIMAL
    # the optimum sits on the stability boundary (margin 1e-6, tolerance 1e-6)
    assert -o.margin - CTOL <= o.max_real_eigenvalue < 0
    assert r.delay.stable_at_zero_delay and 0.06 < r.delay.tau_m < 1.0
    assert r.simulation is None and "simulation" not in r.timings


def test_spread_off_skips_only_the_other_starts_delay_margins(thesis):
    # spread=False (large sweeps) must leave the best start's optimum and delay margin as they are
    # and only drop optimum_spread: the same optimiser and tdinvest calls, so identical numbers
    r = run_scenario(Scenario(simulate=False, spread=False))
    assert thesis.optimum_spread is not None and thesis.optimum_spread["n_same"] >= 1
    assert r.optimum_spread is None and "optimum_spread" not in r.to_json()
    np.testing.assert_array_equal(r.optimization.alpha, thesis.optimization.alpha)
    assert r.delay.tau_m == thesis.delay.tau_m and r.verdict == thesis.verdict


@pytest.mark.parametrize("field, value, parameter", [
    ("spread", "yes", "spread"),
    ("load_N", -1.0, "load_N"),
    ("q", float("nan"), "q"),
    ("b", -2.0, "b"),
    ("Gp", float("inf"), "Gp"),
    ("Gd", "x", "Gd"),
    ("margin", float("nan"), "margin"),
    ("n_starts", 0, "n_starts"),
    ("n_starts", 2.5, "n_starts"),
    ("case", "banana", "case"),
    ("readings", {"reflex_scaling": "beta"}, "readings.reflex_scaling"),
    ("readings", "no_such_set", "readings"),
    ("readings", {"load_height_m": 23.02}, "readings.load_height_m"),
    ("t_end", 0.0, "t_end"),
])
def test_bad_scenario_field_names_parameter(field, value, parameter):
    with pytest.raises(SpineRefInputError) as ei:
        Scenario(**{field: value})
    assert ei.value.parameter is not None and parameter in ei.value.parameter
    assert f"parameter '{ei.value.parameter}'" in str(ei.value)


def test_unknown_scenario_field_is_named():
    with pytest.raises(SpineRefInputError, match="lode_N"):
        Scenario.from_dict({"lode_N": 200.0})
    sc = Scenario(load_N=150.0, q=10.0)
    assert Scenario.from_dict(sc.to_dict()) == sc


# ------------------------------------------------------------------------------ output files
def test_write_results_files(thesis, tmp_path):
    r = thesis
    o = r.optimization
    folder = write_results(r, tmp_path)
    assert folder == tmp_path / r.scenario.folder_name   # label + digest of every field
    js = json.loads((folder / "results.json").read_text(encoding="utf-8"))
    assert js["status"] == "ok"
    assert js["scenario"] == r.scenario.to_dict()
    assert js["optimization"]["power_W"] == o.power
    assert list(js["optimization"]["alpha"]) == list(r.muscle_names)
    assert np.array_equal(list(js["optimization"]["alpha"].values()), o.alpha)
    assert len(js["optimization"]["starts"]) == 5
    assert "simulation" not in js

    with open(folder / "activations.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 90 and [row["muscle"] for row in rows] == list(r.muscle_names)
    a = np.array([float(row["activation"]) for row in rows])
    f = np.array([float(row["force_N"]) for row in rows])
    p = np.array([float(row["power_W"]) for row in rows])
    # written with 10 significant digits: relative rounding ≤ 5e-10 (half a unit in the 10th)
    np.testing.assert_allclose(a, o.alpha, rtol=5e-10, atol=1e-300)
    np.testing.assert_allclose(f, r.problem.fmax * o.alpha, rtol=5e-10, atol=1e-300)
    # per-muscle powers add up to the optimum's power: 5e-10 relative per term (all ≥ 0) plus
    # 90 eps of summation
    assert abs(p.sum() - o.power) <= (5e-10 + 90 * EPS) * o.power
    assert {row["side"] for row in rows} == {"R", "L"}

    ev = np.loadtxt(folder / "eigenvalues.csv", delimiter=",", skiprows=1)
    assert ev.shape == (36, 2)
    np.testing.assert_array_equal(ev[:, 0] + 1j * ev[:, 1], r.eigenvalues)  # %.18e round-trips
    assert ev[:, 0].max() < 0
    for name in ("eigenvalues.png", "activations.png"):
        assert (folder / name).read_bytes()[:8] == PNG_MAGIC
    assert not (folder / "D_t.csv").exists() and not (folder / "D_t.png").exists()
    assert not list(folder.glob(".*.tmp"))           # atomic writes leave no temporaries


def test_write_results_of_failed_run(infeasible, tmp_path):
    folder = write_results(infeasible, tmp_path, plots=True)
    js = json.loads((folder / "results.json").read_text(encoding="utf-8"))
    assert js["status"] == "no optimum: infeasible equilibrium"
    assert js["optimization"]["alpha"] is None and js["optimization"]["power_W"] == "nan"
    # no optimum: no activations, eigenvalue or D(t) plot; the model itself is still drawn
    # (trunk.png, muscles grey: issue 19)
    assert sorted(p.name for p in folder.iterdir()) == ["results.json", "trunk.png"]


def test_write_results_short_simulation(thesis_sim, tmp_path):
    r = thesis_sim
    assert r.status == "ok", r.summary()
    s = r.simulation
    assert s.status == "ok"
    assert math.isclose(s.tau, 0.99 * r.delay.tau_m, rel_tol=1e-12)
    folder = write_results(r, tmp_path)
    D = np.loadtxt(folder / "D_t.csv", delimiter=",", skiprows=1)
    assert D.shape[1] == 3 and D.shape[0] == len(s.t)
    assert D[0, 0] == 0.0 and math.isclose(D[-1, 0], 0.5, rel_tol=0, abs_tol=1e-12)
    assert np.all(np.diff(D[:, 0]) > 0) and np.all(D[:, 1:] >= 0)
    js = json.loads((folder / "results.json").read_text(encoding="utf-8"))
    assert js["simulation"]["tau_s"] == s.tau and js["simulation"]["verdict"] == s.trend.verdict
    assert (folder / "D_t.png").read_bytes()[:8] == PNG_MAGIC


# ------------------------------------------------------------------------------ CLI
def test_cli_run(tmp_path, capsys):
    from spine_ref.cli import main
    # --no-plots: the figures of a run are tested by test_write_results_files and
    # test_face_issue19.py::test_run_writes_the_trunk_figure (drawing them is 3–4 s of CPU)
    code = main(["run", "--no-simulation", "--no-plots", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    sc = Scenario(simulate=False)
    assert f"scenario {sc.label}: stable" in out   # verdict vocabulary (spine_main.VERDICTS)
    assert "optimisation: optimal; metabolic power 33.92 W" in out
    assert "delay margin: margin found" in out
    assert f"results in {tmp_path / sc.folder_name}" in out
    assert (tmp_path / sc.folder_name / "results.json").exists()
    assert not list((tmp_path / sc.folder_name).glob("*.png"))


def test_cli_run_bad_case(tmp_path, capsys):
    from spine_ref.cli import main
    code = main(["run", "--case", "banana", "--no-simulation", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert "option --case" in err and "banana" in err   # the option typed (issue 19)
    assert not any(tmp_path.iterdir())
