"""The curated mutants: small textual patches of spine_ref/ numerical modules, each a bug a
porter of the MATLAB model could plausibly make. A mutant is applied to a temporary copy only
(tools/mutation/runner.py); every ``old`` string must occur exactly once in its file, so a
mutant that no longer matches the code is reported as stale, never silently skipped.

Fields: ``id``; ``module`` (path under the repo); ``edits`` [(old, new), …]; ``what`` (the
bug); ``quantity`` (what a porter got wrong — the check that kills it should be about this);
``expect`` (task ids expected to kill it — run first); ``equivalent`` (None, or why the mutant
cannot change any result the model defines).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

_SPINE_REF = Path(__file__).resolve().parents[2] / "spine_ref"


@dataclass(frozen=True)
class Mutant:
    id: str
    module: str
    edits: tuple
    what: str
    quantity: str
    expect: tuple = ()
    equivalent: str | None = None
    tags: tuple = field(default=())
    #: pytest paths of the module's own tests (the ``--checks`` campaign runs them first)
    own_tests: tuple = field(default=())


def _home(module: str) -> str:
    """``spine_ref/<package>/<module>`` of a module named by its file name (each name is unique
    across spine_ref's packages), else ``verification_tasks/…/<module>`` (the harness's task
    groups and references), or the path given when it names a package already."""
    if "/" in module:
        return "spine_ref/" + module
    for top in (_SPINE_REF, _SPINE_REF.parent / "verification_tasks"):
        found = sorted(p for p in top.rglob(module) if "__pycache__" not in p.parts)
        if len(found) > 1:
            raise ValueError(f"tools/mutation/mutants.py: module {module!r} found {len(found)} "
                             f"times under {top.name}/")
        if found:
            return found[0].relative_to(_SPINE_REF.parent).as_posix()
    raise ValueError(f"tools/mutation/mutants.py: module {module!r} found neither under "
                     "spine_ref/ nor under verification_tasks/")


def _m(id, module, edits, what, quantity, expect=(), equivalent=None, tags=(), own_tests=()):
    if isinstance(edits[0], str):
        edits = (tuple(edits),)
    return Mutant(id, _home(module), tuple(tuple(e) for e in edits), what, quantity,
                  tuple(expect), equivalent, tuple(tags), tuple(own_tests))


MUTANTS: list[Mutant] = [
    _m("fmax-40", "model.py",
       ("SPECIFIC_TENSION_N_PER_CM2 = 46.0", "SPECIFIC_TENSION_N_PER_CM2 = 40.0"),
       "specific tension 40 N/cm² instead of docs/model.md §7's 46", "fmax", ("13.1", "12.1"),
       tags=("planted",)),
    _m("fd-step-rad", "jacobians.py",
       ("LEGACY_STEP = 1e-5 * np.pi / 180.0", "LEGACY_STEP = 1e-5"),
       "FD step 1e−5 rad instead of 1e−5° (57× too large)", "FD step", ("12.4",),
       tags=("planted",)),
    _m("fd-step-10x", "jacobians.py",
       ("LEGACY_STEP = 1e-5 * np.pi / 180.0", "LEGACY_STEP = 1e-4 * np.pi / 180.0"),
       "FD step 1e−4° (10× too large)", "FD step", ("12.4",)),
    _m("xbar-undelayed", "spinedyn.py",
       ("        return f(0.0, x, x)[18:]", "        return f(0.0, x, np.zeros(36))[18:]"),
       "delayed equilibrium solved with the reflexes seeing the reference state, not x̄ "
       "(x(t − τ) = 0 instead of x̄): x̄ off by 2.6e−6 rad", "delayed equilibrium x̄",
       ("16.1", "15.1"), tags=("planted",)),
    _m("xbar-loose", "spinedyn.py",
       ('sol = root(acc, x_start[:18], method="hybr", options={"xtol": 1e-14})',
        'sol = root(acc, x_start[:18], method="hybr", options={"xtol": 1e-2, "maxfev": 3})'),
       "delayed equilibrium stopped after 3 evaluations (a loose solver tolerance)",
       "delayed equilibrium x̄", ("16.1", "15.1")),
    _m("chen-phase-sign", "tdfind.py",
       ("theta = float(np.mod(-np.angle(lam), TWO_PI))",
        "theta = float(np.mod(np.angle(lam), TWO_PI))"),
       "Chen's phase with the wrong sign (λ = e^{+jθ})", "delay margin τm (phase)", ("15.1",),
       tags=("planted",)),
    _m("reflex-gains-swapped", "musclemodel.py",
       ("gr = 1.0 + (Gp * (ML_delayed - x0) + Gd * MV_delayed) / x0",
        "gr = 1.0 + (Gd * (ML_delayed - x0) + Gp * MV_delayed) / x0"),
       "reflex gains Gp and Gd swapped in the reflex factor", "reflex factor α(t)", ("14.1",)),
    _m("reflex-gains-swapped-lin", "jacobians.py",
       ("Jda[:, 18:, :18] = Gp * qddA0.T[:, :, None] * g[:, None, :]\n"
        "    Jda[:, 18:, 18:] = Gd * qddA0.T[:, :, None] * g[:, None, :]",
        "Jda[:, 18:, :18] = Gd * qddA0.T[:, :, None] * g[:, None, :]\n"
        "    Jda[:, 18:, 18:] = Gp * qddA0.T[:, :, None] * g[:, None, :]"),
       "reflex gains swapped in the delayed Jacobian Jd", "delayed Jacobian Jd / τm", ("15.1",)),
    _m("rotation-transposed", "rotationmatrices.py",
       ("    return Rall, dRdq, dR, W, omega, cb",
        "    return np.swapaxes(Rall, -1, -2), dRdq, dR, W, omega, cb"),
       "rotation matrices returned transposed (Franklin's N → body form)", "rotation R_b",
       ("4.1",)),
    _m("pelvis-rotation-sign", "rotationmatrices.py",
       ("Rall[..., 6, :, :] = ((1.0, 0.0, 0.0), (0.0, c6, -s6), (0.0, s6, c6))",
        "Rall[..., 6, :, :] = ((1.0, 0.0, 0.0), (0.0, c6, s6), (0.0, -s6, c6))"),
       "pelvis lordosis rotation clockwise", "pelvis rotation", ("4.1",)),
    _m("density-1000", "musclemodel.py",
       ("MUSCLE_DENSITY_KG_PER_M3 = 1059.7", "MUSCLE_DENSITY_KG_PER_M3 = 1000.0"),
       "muscle density 1000 kg/m³ (water) instead of 1059.7", "muscle density / masses",
       ("13.1", "12.6")),
    _m("disc-sign", "ivd_calcs.py",
       ("        M = -(params.IKp * phin + params.IDp * w", "        M = (params.IKp * phin + params.IDp * w"),
       "disc moment with the wrong sign (pushes away from the neutral posture)", "disc moment",
       ("10.1",)),
    _m("disc-absolute-omega", "ivd_calcs.py",
       ("    w = om - np.concatenate([om[..., 1:, :], np.zeros(om.shape[:-2] + (1, 3))], axis=-2)",
        "    w = om"),
       "disc damping on the absolute angular velocity instead of the relative one",
       "disc damping moment", ("10.1",)),
    _m("muscle-slot-off-by-one", "load_musclefile.py",
       ("    return (0,) + tuple(range(2, k)) + (1,)", "    return (0,) + tuple(range(1, k))"),
       "path slots in storage order (terminal right after the origin, nodes after it)",
       "muscle path order", ("7.1", "6.1")),
    _m("inertia-I11-la", "model_parameters.py",
       ("        i = np.stack([m * (3 * self.lb**2 + L**2) / 12,",
        "        i = np.stack([m * (3 * self.la**2 + L**2) / 12,"),
       "I11 with la instead of lb", "body inertia", ("1.1", "9.2")),
    _m("gravity-9.8", "model_parameters.py", ("    g: float = 9.81", "    g: float = 9.8"),
       "g = 9.8 instead of 9.81 m/s²", "gravity g", ("1.1",)),
    _m("pelvis-spacing", "origin_body.py",
       ("    O[..., 5, :] = Lp * R[..., 6, :, 2]", "    O[..., 5, :] = L[5] * R[..., 6, :, 2]"),
       "L5's origin from L5's spacing instead of the pelvis connection height Lp",
       "body origins", ("5.1",)),
    _m("coriolis-term", "dynam.py",
       ("alpha = d2 * cross(w1, u2) + d3 * cross(w1 + d2 * u2, u3)",
        "alpha = d2 * cross(w1, u2) + d3 * cross(w1, u3)"),
       "angular-acceleration bias missing the θ̇2·u2 × u3 term", "Coriolis vector Cm",
       ("9.1", "9.3a")),
    _m("gyroscopic-sign", "dynam.py",
       ("    tau = Iaw[..., 0] + cross(w, Iaw[..., 1]) + cross(r, F)",
        "    tau = Iaw[..., 0] - cross(w, Iaw[..., 1]) + cross(r, F)"),
       "gyroscopic term ω × Iω with the wrong sign", "Coriolis vector Cm", ("9.1", "9.3a")),
    _m("gravity-sign", "spineacc.py",
       ("(wrench_to_Q(fr, F, tau) - Cm - Gm)", "(wrench_to_Q(fr, F, tau) - Cm + Gm)"),
       "gravity added instead of subtracted in θ̈", "passive accelerations qddP / beq",
       ("12.1",)),
    _m("dead-load-reversed", "rotateforce.py",
       ("        cached = _unit(Ea0[:, 5:8] - Ea0[:, 1:4])", "        cached = _unit(Ea0[:, 1:4] - Ea0[:, 5:8])"),
       "dead load pointing from the terminal to the origin (upwards)", "load direction",
       ("12.1", "11.1")),
    _m("muscle-moment-sign", "generalized_force.py",
       ("    tau = np.swapaxes(FT[..., 3:, :], -1, -2) - cross(geo.O, F)",
        "    tau = np.swapaxes(FT[..., 3:, :], -1, -2) + cross(geo.O, F)"),
       "muscle moments about the ground origin shifted with the wrong sign",
       "muscle generalised force", ("11.1",)),
    _m("stiffness-no-x0", "musclemodel.py",
       ("    g = 1.0 + (q * (ML - x0) + b * MV) / x0\n    dA = fmax_N * g",
        "    g = 1.0 + (q * (ML - x0) + b * MV)\n    dA = fmax_N * g"),
       "Bergmark stiffness and damping not divided by x0", "muscle force (stiffness term)",
       ("13.1",)),
    _m("reflex-damping-sign", "musclemodel.py",
       ("    gp = 1.0 + (q * (ML - x0) + b * MV) / x0",
        "    gp = 1.0 + (q * (ML - x0) - b * MV) / x0"),
       "muscle damping with the wrong sign in the reflex model", "reflex muscle force",
       ("14.1",)),
    _m("reflex-ignored", "musclemodel.py",
       ("        F = fmax_N * at * gp\n", "        F = fmax_N * alpha0 * gp\n"),
       "reflex activation α(t) dropped from the tension (α0 used)", "reflex muscle force",
       ("14.1",)),
    _m("cost-weights-swapped", "costfun.py",
       (("SLOW_W_PER_KG = 74.0 * 0.5", "SLOW_W_PER_KG = 111.0 * 0.5"),
        ("FAST_W_PER_KG = 111.0 * 0.5", "FAST_W_PER_KG = 74.0 * 0.5")),
       "slow- and fast-fibre maintenance heat swapped", "metabolic power", ("12.6",)),
    _m("cost-half-pi", "costfun.py", ("_HALF_PI = 0.5 * np.pi", "_HALF_PI = np.pi"),
       "sin(απ) instead of sin(απ/2)", "metabolic power", ("12.6",)),
    _m("velocity-origin-sign", "kinematics.py",
       ("+ dO[:, b].reshape(batch + (3, 1))", "- dO[:, b].reshape(batch + (3, 1))"),
       "point velocity with the origin velocity subtracted", "muscle velocity MV", ("7.1",)),
    _m("mv-origin-velocity", "rotate_anatomy.py",
       ("np.concatenate([Rd, kin.dO[..., None]], axis=-1)",
        "np.concatenate([Rd, -kin.dO[..., None]], axis=-1)"),
       "muscle-path point velocities with the body-origin velocity subtracted",
       "muscle velocity MV", ("7.1",)),
    _m("moment-arm-sign", "rotate_anatomy.py",
       ("dJ = np.take(J, model.seg_b, axis=-3) - np.take(J, model.seg_a, axis=-3)",
        "dJ = np.take(J, model.seg_a, axis=-3) - np.take(J, model.seg_b, axis=-3)"),
       "segment Jacobian taken from the far end to the near end (moment arms ∂ML/∂θ negated)",
       "moment arms ∂ML/∂θ", ("12.1", "12.4")),
    _m("D-sample-mean", "stability_metrics.py",
       ("    return (0.5 * (Y[..., 1:] + Y[..., :-1]) * dt).sum(axis=-1) / (t[-1] - t[0])",
        "    return (0.5 * (Y[..., 1:] + Y[..., :-1]) * dt).sum(axis=-1) / t.size"),
       "time mean of D(t) divided by the number of samples instead of the duration",
       "D(t) normalisation", ("16.1",)),
    _m("D-abs-mean", "stability_metrics.py",
       ("        scale = np.abs(mean)\n", "        scale = mean\n"),
       "D(t) normalised by the signed mean", "D(t) normalisation", ("16.1",),
       equivalent="D = sqrt(Σ (dev/scale)²): the square removes the sign of the scale, so every "
                  "D(t) is bit-identical (IEEE: x/(−m) = −(x/m)); only the optional diagnostic "
                  "`return_scales` output changes sign, which no model result or task uses"),
    _m("dde-no-step-cap", "dde.py",
       ("    hmax = tau if max_step is None else min(float(max_step), tau)",
        "    hmax = np.inf if max_step is None else float(max_step)"),
       "method of steps without the step cap h ≤ τ (delayed values extrapolated)",
       "DDE solution", ("16.1",)),
    _m("disturbance-on-velocity", "spinedyn.py",
       ("    x_start[0] += math.radians(sc.disturbance_deg)  # body 0 flexion",
        "    x_start[18] += math.radians(sc.disturbance_deg)  # body 0 flexion"),
       "disturbance applied to body 0's angular velocity instead of its angle",
       "simulation initial state", ("16.1",)),
    _m("margin-sign", "nlcon.py", ("DEFAULT_MARGIN = 1e-6", "DEFAULT_MARGIN = -1e-6"),
       "stability margin with the wrong sign (allows Re λ up to +1e−6)",
       "stability constraint", ("12.5", "15.1")),
    _m("hurwitz-on-Ji", "tdinvest.py",
       ("    alpha0 = float(np.max(np.linalg.eigvals(Ji + Jd).real))",
        "    alpha0 = float(np.max(np.linalg.eigvals(Ji).real))"),
       "zero-delay stability tested on Ji alone", "delay margin status", ("15.1",)),
    _m("tdfmax-half", "tdfmax.py", ("    return float(min(bounds))", "    return float(0.5 * min(bounds))"),
       "frequency sweep bounded at half the norm bound (misses fast crossings)",
       "delay margin (sweep range)", ("15.1",)),
    _m("t4-height", "load_forcefile.py",
       ("T4_HEIGHT_M = round(8.5 / 12 * _RIB2_Z_M, 4)", "T4_HEIGHT_M = round(9.5 / 12 * _RIB2_Z_M, 4)"),
       "load at T3's level (9.5/12) instead of T4's", "load attachment point", ("3.1",)),
]

#: For a surviving non-equivalent mutant: what check is missing (filled in from a campaign).
SURVIVOR_NOTES: dict[str, str] = {
    "velocity-origin-sign":
        "kinematics.point_kinematics' velocity output feeds no model quantity (MV comes from "
        "the homogeneous path product of rotate_anatomy, mutant mv-origin-velocity; loads are "
        "velocity-free), so no task output can see it — equivalent for every model result, but "
        "the public function is wrong: the unit tests (tests/test_kinematics.py) check it. A task "
        "check would need a new output array, i.e. new golden arrays (frozen in issue 13).",
    "moment-arm-sign":
        "rotate_anatomy.muscle_lengths(..., jacobian=True) feeds no model quantity (the model's "
        "generalised forces come from the segment wrenches of generalized_force, its ∂ML/∂θ in "
        "the Jacobians from the affine split), so no task output can see it — equivalent for "
        "every model result, but the public function is wrong; tests/test_kinematics.py and "
        "tests/test_generalized_force.py call it. A task check needs a new output array (golden "
        "arrays frozen in issue 13).",
    "dde-no-step-cap":
        "the tasks' delay equations all have τ at or above the solver's natural step, where the "
        "method of steps without the cap h ≤ τ stays within the 10·(AbsTol + RelTol) tolerance; "
        "the missing check is a delay far below the natural step (the unit test "
        "tests/test_dde.py::test_small_delay, τ = 1e−3 s), which as a 16.1 check needs a new "
        "output array and so new golden arrays (frozen in issue 13).",
}


# ---------------------------------------------------------------------------------------------
# Issue 30: faults that loosen a check — in the harness, the oracle's tolerance builders, the
# file limits, the budgets, the "best of"/"any/all"/membership rules and the searches' plumbing
# (the newest modules; the 12.2/15.1/16.1 checks are another campaign's). Run by
# ``python -m tools.mutation --checks``: each mutant's own tests (the issue-30 test file first, it
# is sub-second to seconds, then the module's older test file), then — only for a survivor — the
# whole default run (the README's ``python -m pytest -q``).
_FL = ("tests/test_file_limits_near_miss.py", "tests/test_hostile_files.py")
_BUDGET = ("tests/test_budget_paths.py", "tests/test_task_budget.py")
_OPT = ("tests/test_best_of_rules.py", "tests/test_optimality.py")
_P1 = ("tests/test_best_of_rules.py", "tests/test_phase_one.py")
_RESCUE = ("tests/test_best_of_rules.py", "tests/test_optimize_rescue.py")
_QC = ("tests/test_search_plumbing.py", "tests/test_sweep_qcritical.py")
_ID = ("tests/test_search_plumbing.py", "tests/test_identification.py")
_REPORT = ("tests/test_search_plumbing.py", "tests/test_report_format.py")
_TOL = ("tests/test_task_tolerances_near_miss.py",)   # 12.1/12.4: no older unit test but the tasks
_EIG = ("tests/test_eigen_tolerances.py", "tests/test_task12_candidates.py")

CHECK_MUTANTS: list[Mutant] = [
    _m("zip-limit-per-member", "file_limits.py",
       ("    total = sum(i.file_size for i in infos)",
        "    total = max((i.file_size for i in infos), default=0)"),
       "zip size limit applied per member instead of in total (a bomb over many members passes)",
       "zip total limit", own_tests=_FL),
    _m("xml-scan-no-tail", "file_limits.py",
       ("                        tail = block[-_XML_DECLARATION_TAIL:]",
        "                        tail = b\"\""),
       "XML scan carries nothing over between chunks (a declaration across a boundary passes)",
       "XML declaration guard", own_tests=_FL),
    _m("xml-scan-ascii-only", "file_limits.py",
       ('                          for enc in ("ascii", "utf-16-le", "utf-16-be"))',
        '                          for enc in ("ascii",))'),
       "XML scan looks for ASCII declarations only (a UTF-16 part's declaration passes)",
       "XML declaration guard", own_tests=_FL),
    _m("mat-total-per-element", "file_limits.py",
       ("                d = zlib.decompressobj()\n",
        "                d = zlib.decompressobj()\n                inflated = 0\n"),
       ".mat inflation limit counted per compressed element instead of in total",
       ".mat total limit", own_tests=_FL),
    _m("crc-traceback", "file_limits.py",
       ("            except (zipfile.BadZipFile, zlib.error, EOFError) as exc:",
        "            except (zlib.error, EOFError) as exc:"),
       "a member holding other data than its header declares escapes as a zipfile traceback",
       "declared ≠ held size", own_tests=_FL),
    _m("npz-limit-loose", "file_limits.py",
       ("            if n > limit:\n                raise SpineRefInputError(\n                    f\"array '",
        "            if n > 2 * limit:\n                raise SpineRefInputError(\n                    f\"array '"),
       "an .npz array refused only above twice its limit", ".npz array limit", own_tests=_FL),
    _m("zip-members-off-by-one", "file_limits.py",
       ("    if len(infos) > MAX_ZIP_MEMBERS:", "    if len(infos) > MAX_ZIP_MEMBERS + 1:"),
       "one zip member more than the limit let through", "zip member count", own_tests=_FL),
    _m("budget-only-under-pytest", "registry.py",
       ("        with time_limit(budget):\n            out = t.outputs_fn(ctx)",
        "        with (time_limit(budget) if \"pytest\" in __import__(\"sys\").modules\n"
        "              else contextlib.nullcontext()):\n            out = t.outputs_fn(ctx)"),
       "the CPU-time budget armed only under pytest (CLI and API run without a limit)",
       "task budget", own_tests=_BUDGET),
    _m("budget-child-no-rlimit", "registry.py",
       ("        resource.setrlimit(resource.RLIMIT_CPU, (soft, soft + 1))",
        "        resource.getrlimit(resource.RLIMIT_CPU)"),
       "the bounded child process gets no CPU-time limit (a native hang runs to the wall guard)",
       "budget over a native hang", own_tests=_BUDGET),
    _m("osim-sim-in-process", "opensim_model.py",
       ("        armed_budget() is not None\n", "        False\n"),
       "OpenSim simulations run in the task's process under a budget (a native hang is unbounded)",
       "budget over a native hang", own_tests=_BUDGET),
    _m("kkt-unsigned", "optimality.py",
       ("    lb = np.r_[np.full(As.shape[0], -np.inf), np.zeros(M.shape[1] - As.shape[0])]",
        "    lb = np.full(M.shape[1], -np.inf)"),
       "KKT multipliers of the inequalities not sign-constrained", "optimal-set membership (KKT)",
       own_tests=_OPT),
    _m("tau-spread-inf", "optimality.py",
       ("    fin = [t for t in vals if np.isfinite(t)]", "    fin = vals"),
       "an infinite τm in the spread widens it to everything", "optimal-set membership (τm)",
       own_tests=_OPT),
    _m("bounds-one-side", "optimality.py",
       ("    bviol = float(max(0.0, -a.min(), a.max() - 1.0))",
        "    bviol = float(max(0.0, a.max() - 1.0))"),
       "membership's bound check ignores the lower bound", "optimal-set membership (bounds)",
       own_tests=_OPT),
    _m("phase-one-last-start", "phase_one.py",
       ('            if pt["equilibrium_ok"] and pt["bounds_ok"] and pt["max_real_eigenvalue"] < best[0]:',
        '            if pt["equilibrium_ok"] and pt["bounds_ok"]:'),
       "phase one's certificate from the last start instead of the best", "phase-one certificate",
       own_tests=_P1),
    _m("rescue-on-any", "optimize.py",
       ("                and not any(s.feasible for s in starts)):",
        "                and not all(s.feasible for s in starts)):"),
       "rescue starts when any seeded start fails instead of all", "rescue starts",
       own_tests=_RESCUE),
    _m("best-start-last", "optimize.py",
       ("        best = min(feas, key=lambda s: s.power)", "        best = feas[-1]"),
       "the result is the last feasible start, not the least power", "best of the starts",
       own_tests=_RESCUE),
    _m("qcrit-probe-drops-build", "studies.py",
       ("                runs[q], r = stable_point_exists(sc, warm=above + below, build=build)",
        "                runs[q], r = stable_point_exists(sc, warm=above + below)"),
       "the model variant dropped on its way to the phase-one probes", "critical stiffness of a variant",
       own_tests=("tests/test_search_plumbing.py", "tests/test_studies.py")),
    _m("variant-dropped", "reproduce.py",
       ("    build = None if mv.is_default else mv.build", "    build = None"),
       "critical_gain searches the base model whatever the variant (4.1 instead of 8.1–8.3)",
       "critical stiffness of a variant", own_tests=_ID),
    _m("factor-replaces-scale", "reproduce.py",
       ("disc_stiffness_scale=sc.disc_stiffness_scale\n                         * self.disc_stiffness_factor",
        "disc_stiffness_scale=self.disc_stiffness_factor"),
       "the variant's disc factor replaces the scenario's disc scale instead of multiplying it",
       "disc stiffness of a variant", own_tests=_ID),
    _m("sweep-step-dropped", "sweep.py",
       ("        r = q_critical(sc, q_lo=q_lo, q_hi=q_hi, step=step)",
        "        r = q_critical(sc, q_lo=q_lo, q_hi=q_hi)"),
       "a q_critical sweep's step not passed to its search (the default 0.1 used)",
       "q_critical sweep grid", own_tests=_QC),
    _m("round-binary", "report.py",
       ("    d = Decimal(repr(float(x)))", "    d = Decimal(float(x))"),
       "a failing error rounded up from its binary value (0.0011 printed 0.0012)",
       "report rounding", own_tests=_REPORT),
    _m("band-strict", "report.py",
       ("    if tol > 0.0 and err * 10.0 <= tol:", "    if tol > 0.0 and err * 10.0 < tol:"),
       "an error of exactly a tenth of its tolerance printed with digits instead of its decade",
       "report banding", own_tests=_REPORT),
    _m("fd-tol-10x", "group12.py",
       ("    fd_tol = 64 * EPS * fmag / FD_STEP_RAD", "    fd_tol = 640 * EPS * fmag / FD_STEP_RAD"),
       "12.4's re-formed forward-difference tolerance 10× loose", "12.4 Jacobian tolerance",
       own_tests=_TOL),
    _m("aeq-tol-cond-squared", "group12.py",
       ("    tolA = 16 * cond * EPS * float(np.max(np.abs(Aeq_ref)))",
        "    tolA = 16 * cond ** 2 * EPS * float(np.max(np.abs(Aeq_ref)))"),
       "12.1's Aeq tolerance with the condition number of Mm squared", "12.1 Aeq tolerance",
       own_tests=_TOL),
    _m("eig-tol-column-axis", "group12.py",
       ("    E_row = 2.0 * np.max(np.abs(J_twin - J), axis=1)",
        "    E_row = 2.0 * np.max(np.abs(J_twin - J), axis=0)"),
       "12.5's forward-difference round-off bound built along the columns instead of the rows",
       "12.5 eigenvalue tolerance", own_tests=_EIG),
    _m("eig-tol-kappa-squared", "group12.py",
       ("    fd_i = kappa * (np.abs(vl).T @ E_row)", "    fd_i = kappa ** 2 * (np.abs(vl).T @ E_row)"),
       "12.5's round-off term multiplied by the condition number twice",
       "12.5 eigenvalue tolerance", own_tests=_EIG),
    _m("eig-tol-no-twin-factor", "group12.py",
       ("    E_row = 2.0 * np.max(", "    E_row = 20.0 * np.max("),
       "12.5's twin difference taken ×20 instead of ×2 (the tolerance 10× loose)",
       "12.5 eigenvalue tolerance", own_tests=_EIG),
]

# the tolerances the first round left without a near miss (issue 30, second round): each loosened
# tenfold (or its floor raised tenfold); tests/test_near_miss_tolerances.py first
_NM = "tests/test_near_miss_tolerances.py"
_NM12 = (_NM, "tests/test_task_tolerances_near_miss.py")
_NMOPT = (_NM, "tests/test_best_of_rules.py", "tests/test_optimality.py")

CHECK_MUTANTS += [
    _m("g126-psum-p1-10x", "group12.py",
       ("    return 8 * EPS * P1 + (90 + 40) * EPS * float(P_ref)",
        "    return 80 * EPS * P1 + (90 + 40) * EPS * float(P_ref)"),
       "12.6's P(α*) vs written-out-sum tolerance: its 8·eps·P(1) term 10× loose",
       "12.6 power tolerance", own_tests=_NM12),
    _m("g126-psum-p-10x", "group12.py",
       ("    return 8 * EPS * P1 + (90 + 40) * EPS * float(P_ref)",
        "    return 8 * EPS * P1 + (900 + 400) * EPS * float(P_ref)"),
       "12.6's P(α*) vs written-out-sum tolerance: its 130·eps·P term 10× loose",
       "12.6 power tolerance", own_tests=_NM12),
    _m("g126-kkt-10x", "group12.py",
       ("    tol = 2 * (parts", "    tol = 20 * (parts"),
       "12.6's first-order KKT estimate taken ×20 instead of ×2 (the tolerance 10× loose)",
       "12.6 second-formulation tolerance", own_tests=_NM12),
    _m("g126-kkt-nu-10x", "group12.py",
       ('    parts = {"equilibrium": float(np.abs(nu)', '    parts = {"equilibrium": 10 * float(np.abs(nu)'),
       "12.6's first-order KKT estimate: the equilibrium multipliers' term 10× loose",
       "12.6 second-formulation tolerance", own_tests=_NM12),
    _m("g126-gate-eq-10x", "group12.py",
       ("            and float(np.max(np.abs(problem.Aeq @ a - problem.beq) / sc)) <= 10 * CTOL",
        "            and float(np.max(np.abs(problem.Aeq @ a - problem.beq) / sc)) <= 100 * CTOL"),
       "12.6's comparison gate: equilibrium to 100·ctol instead of 10·ctol",
       "12.6 comparison gate", own_tests=_NM12),
    _m("g126-gate-bounds-10x", "group12.py",
       ("    return (float(max(0.0, -a.min(), a.max() - 1.0)) <= CTOL",
        "    return (float(max(0.0, -a.min(), a.max() - 1.0)) <= 10 * CTOL"),
       "12.6's comparison gate: bounds to 10·ctol instead of ctol",
       "12.6 comparison gate", own_tests=_NM12),
    _m("g9-tol-10x", "group09.py",
       ("def _tol(ref, k=128):", "def _tol(ref, k=1280):"),
       "group 9's round-off tolerance 1280·eps·max(1, max|ref|) instead of 128·eps",
       "group 9 dynamics tolerance", own_tests=(_NM,)),
    _m("g9-tol-floor-10", "group09.py",
       ("    return k * EPS * max(1.0, float(np.max(np.abs(ref))))",
        "    return k * EPS * max(10.0, float(np.max(np.abs(ref))))"),
       "group 9's tolerance floored at 10 instead of 1 (Cm, Mm < 1: 10× loose)",
       "group 9 dynamics tolerance", own_tests=(_NM,)),
    _m("g94-tol-10x", "group09.py",
       ("    tol = 32 * EPS  #", "    tol = 320 * EPS  #"),
       "9.4's partial-velocity tolerance 320·eps instead of 32·eps", "9.4 tolerance",
       own_tests=(_NM,)),
    _m("same-opt-rel-10x", "optimality.py",
       ("SAME_OPTIMUM_REL = 1e-5", "SAME_OPTIMUM_REL = 1e-4"),
       "\"the same optimum\" 1e−4 relative instead of 10× SLSQP's ftol 1e−5",
       "same-optimum tolerance", own_tests=_NMOPT),
    _m("membership-floor-10", "optimality.py",
       ("    tolP = same_rel * max(abs(power_ref), 1.0)", "    tolP = same_rel * max(abs(power_ref), 10.0)"),
       "membership's power check floored at 10 W instead of 1 W", "optimal-set membership (power)",
       own_tests=_NMOPT),
    _m("tau-spread-rel-10x", "optimality.py",
       ("def tau_in_spread(tau: float, taus, rel: float = 1e-6) -> bool:",
        "def tau_in_spread(tau: float, taus, rel: float = 1e-5) -> bool:"),
       "τm spread widened by 1e−5 relative instead of 1e−6", "optimal-set membership (τm)",
       own_tests=_NMOPT),
    _m("spread-rel-10x", "spine_main.py",
       ("            and s.power <= best.power * (1 + rel)]",
        "            and s.power <= best.power * (1 + 10 * rel)]"),
       "optimum_spread takes starts within 10·SAME_OPTIMUM_REL of the best as the same optimum",
       "optimum spread", own_tests=(_NM, "tests/test_spine_main.py")),
    _m("trend-tol-10x", "reproduce.py",
       ("    tolP = max(abs(P[q]) for q in qs) * SAME_OPTIMUM_REL",
        "    tolP = max(abs(P[q]) for q in qs) * 10 * SAME_OPTIMUM_REL"),
       "ch4_trend's 'non-increasing' allows rises of 10·SAME_OPTIMUM_REL·max P",
       "qualitative claim tolerance", own_tests=(_NM, "tests/test_blind_spots.py")),
]

# the sweep (issue 30, second round): the round-off and rounding tolerances of the cheap tasks,
# one fault per group, each 10× loose; tests/test_near_miss_round_off.py
_RO = ("tests/test_near_miss_round_off.py",)


def _ro(id, module, old, new, what, quantity):
    return _m(id, module, (old, new), what, quantity, own_tests=_RO)


CHECK_MUTANTS += [
    _ro("g1-inertia-10x", "group01.py", "INERTIA_TOL = 1e-16", "INERTIA_TOL = 1e-15",
        "1.1's body-0 inertia tolerance 1e−15 instead of 1e−16", "1.1 tolerance"),
    _ro("g2-pcsa-sum-10x", "group02.py", "PCSA_SUM_TOL = 90 * 2.2e-16 * 340",
        "PCSA_SUM_TOL = 900 * 2.2e-16 * 340", "Σ PCSA tolerance 900·eps·340 instead of 90·eps·340",
        "2.1/2.3 tolerance"),
    _ro("g2-source-diff-10x", "group02.py", "SOURCE_DIFF_TOL_M = 1.01e-4",
        "SOURCE_DIFF_TOL_M = 1.01e-3", "2.2's point differences within 1 mm instead of the "
        "tables' rounding 0.1 mm", "2.2 rounding tolerance"),
    _ro("g3-height-10x", "group03.py", "              5e-5 + 1e-16,", "              5e-4 + 1e-16,",
        "3.1's load height within 0.5 mm instead of the 0.05 mm half unit", "3.1 rounding tolerance"),
    _ro("g4-tol-r-10x", "group04.py", "TOL_R = 10 * EPS", "TOL_R = 100 * EPS",
        "4.1's rotation-matrix tolerance 100·eps instead of 10·eps", "4.1 tolerance"),
    _ro("g4-orth-10x", "group04.py", 'check("max |RᵀR − I|", orth, 20 * EPS',
        'check("max |RᵀR − I|", orth, 200 * EPS', "4.1's orthogonality tolerance 200·eps",
        "4.1 tolerance"),
    _ro("g5-tol-o-10x", "group05.py", "TOL_O = 6 * 10 * EPS * 0.5", "TOL_O = 6 * 100 * EPS * 0.5",
        "5.1's origin tolerance 300·eps instead of 30·eps", "5.1 tolerance"),
    _ro("g6-tol-ma-10x", "group06.py", "TOL_MA = 40 * EPS", "TOL_MA = 400 * EPS",
        "6.1's muscle-point tolerance 400·eps instead of 40·eps", "6.1 tolerance"),
    _ro("g7-hand-10x", "group07.py", '                20 * EPS, "sums of ≤ 5 segment lengths',
        '                200 * EPS, "sums of ≤ 5 segment lengths',
        "7.2's hand ML tolerance 200·eps instead of 20·eps", "7.2 tolerance"),
    _ro("g8-ea-10x", "group08.py", 'compare("Ea vs independent rotation", out["Ea"], ref, 40 * EPS,',
        'compare("Ea vs independent rotation", out["Ea"], ref, 400 * EPS,',
        "8.1's load-point tolerance 400·eps instead of 40·eps", "8.1 tolerance"),
    _ro("g8-force-10x", "group08.py", 'out["F"], [[0.0, 0.0, -200.0]], 1e-13,',
        'out["F"], [[0.0, 0.0, -200.0]], 1e-12,', "8.2's dead-load force tolerance 1e−12 N",
        "8.2 tolerance"),
    _ro("g10-2-mis-10x", "group10.py", "mis, np.zeros(mis.shape), 160 * EPS,",
        "mis, np.zeros(mis.shape), 1600 * EPS,", "10.2's misalignment tolerance 1600·eps",
        "10.2 tolerance"),
    _ro("g13-tolf-10x", "group13.py", "    tol_f = 16 * EPS * scale", "    tol_f = 160 * EPS * scale",
        "13.1's muscle-force tolerance 160·eps·max|dA| instead of 16·eps", "13.1 tolerance"),
    _ro("g13-hand-10x", "group13.py", "TOL_HAND = 2e-11", "TOL_HAND = 2e-10",
        "13.1's hand-case tolerance 2e−10 N instead of 2e−11 N", "13.1 tolerance"),
]

# the harness's own limits (issue 30 sweep of spine_ref/harness/): tests/test_near_miss_harness.py
_HN = ("tests/test_near_miss_harness.py", "tests/test_golden_check.py")
CHECK_MUTANTS += [
    _m("golden-rtol-10x", "harness/golden.py", ("DEFAULT_RTOL = 1e-11", "DEFAULT_RTOL = 1e-10"),
       "the golden check's default tolerance 1e−10 instead of 1e−11", "golden tolerance",
       own_tests=_HN),
    _m("golden-solver-10x", "harness/golden.py",
       ("SOLVER_GROUPS = {12: 1e-5, 15: 1e-2, 16: 1e-2}", "SOLVER_GROUPS = {12: 1e-4, 15: 1e-2, 16: 1e-2}"),
       "group 12's golden tolerance 1e−4 instead of its solver's 1e−5", "golden tolerance",
       own_tests=_HN),
    _m("golden-floor-10", "harness/golden.py",
       ("            scale = max(1.0, float(np.abs(g[fin]).max(initial=0.0)))",
        "            scale = max(10.0, float(np.abs(g[fin]).max(initial=0.0)))"),
       "the golden check's scale floored at 10 instead of 1", "golden tolerance", own_tests=_HN),
    _m("dedupe-10x", "harness/golden.py",
       ("    keep = np.concatenate([[True], np.diff(t) > 1e-12 * (t[-1] - t[0])])",
        "    keep = np.concatenate([[True], np.diff(t) > 1e-11 * (t[-1] - t[0])])"),
       "breakpoints de-duplicated within 1e−11 of the span instead of 1e−12 (a real step dropped)",
       "breakpoint de-duplication", own_tests=_HN),
    _m("plausible-10x", "harness/oracle.py", ("PLAUSIBLE_FACTOR = 1e6", "PLAUSIBLE_FACTOR = 1e7"),
       "the oracle's plausibility gate at 1e7 × the reference instead of 1e6",
       "plausibility gate", own_tests=("tests/test_near_miss_harness.py",)),
]
CHECK_MUTANTS += [
    _ro("g10-1-angle-10x", "group10.py", "TOL_ANGLE = 64 * EPS", "TOL_ANGLE = 640 * EPS",
        "10.1's disc-angle tolerance 640·eps instead of 64·eps", "10.1 tolerance"),
    _ro("g10-1-rate-10x", "group10.py", "(phi_p - phi_m) / (2 * H_FD), 1e-8,",
        "(phi_p - phi_m) / (2 * H_FD), 1e-7,",
        "10.1's planar-angle-rate tolerance 1e−7 instead of 1e−8", "10.1 tolerance"),
]
CHECK_MUTANTS += [
    _ro("g10-2-broken-any", "group10.py", "bool(np.all(mis > 1e3 * tol)),",
        "bool(np.any(mis > 1e3 * tol)),",
        "10.2: a wrong decomposition rejected when misaligned on any disc instead of every disc",
        "10.2 all/any rule"),
    _ro("g10-2-broken-10x", "group10.py", "bool(np.all(mis > 1e3 * tol)),",
        "bool(np.all(mis > 1e2 * tol)),",
        "10.2: a wrong decomposition needs only 1e2 × the tolerance instead of 1e3", "10.2 limit"),
    _ro("g10-2-shear-band-10x", "group10.py",
        "bool(mis[2] > 0.5e-6 and mis[2] < 2e-6 and mis[1] > tol[1]",
        "bool(mis[2] > 0.5e-6 and mis[2] < 2e-5 and mis[1] > tol[1]",
        "10.2: the sheared disc's misalignment band (0.5e−6, 2e−5) instead of (0.5e−6, 2e−6)",
        "10.2 band"),
]
CHECK_MUTANTS += [
    _ro("g14-hand-10x", "group14.py", "TOL_HAND = 2e-11", "TOL_HAND = 2e-10",
        "14.1's hand-case tolerance 2e−10 N instead of 2e−11 N", "14.1 tolerance"),
    _ro("g14-tol-10x", "group14.py", "    tol = 32 * EPS * scale   # products/sums",
        "    tol = 320 * EPS * scale   # products/sums",
        "14.1's reflex-identity tolerance 320·eps·scale instead of 32·eps", "14.1 tolerance"),
    _ro("g14-ratio-10x", "group14.py", "abs(d2 / d3 - 100.0), 1.0,", "abs(d2 / d3 - 100.0), 10.0,",
        "14.1's quadratic agreement of the variants within ±10 of 100 instead of ±1",
        "14.1 tolerance"),
    _m("g14-reflex-rhs-10x", "group14.py", ("REFLEX_RHS_REL_TOL = 1e-11", "REFLEX_RHS_REL_TOL = 1e-10"),
       "14.1's trunk reflex RHS tolerance 1e−10 of max|θ̈| instead of 1e−11", "14.1 tolerance",
       own_tests=("tests/test_near_miss_reflex_rhs.py",)),
]
CHECK_MUTANTS += [
    _ro("g7-tol-ml-10x", "group07.py", "TOL_ML = 100 * EPS  #", "TOL_ML = 1000 * EPS  #",
        "7.1's muscle-length tolerance 1000·eps instead of 100·eps", "7.1 tolerance"),
    _ro("g7-tol-mv-10x", "group07.py", "TOL_MV = 200 * EPS  #", "TOL_MV = 2000 * EPS  #",
        "7.1's lengthening-speed tolerance 2000·eps instead of 200·eps", "7.1 tolerance"),
    _m("optimality-tol-10x", "reproduce.py",
       ("OPTIMALITY_TOL_REL = 1e-6", "OPTIMALITY_TOL_REL = 1e-5"),
       "a published number's optimiser term 1e−5·|value| instead of fmincon's 1e−6",
       "published-number tolerance", own_tests=(_NM, "tests/test_reproduce.py")),
]
CHECK_MUTANTS += [
    _ro("g11-tol-m-10x", "group11.py", "    tol_m = 64 * EPS * float(np.sum(np.abs(T))) * 0.6",
        "    tol_m = 640 * EPS * float(np.sum(np.abs(T))) * 0.6",
        "11.1's muscle virtual-work tolerance 640·eps·Σ|T|·0.6 m instead of 64·eps", "11.1 tolerance"),
    _ro("g11-tol-d-10x", "group11.py", "    tol_d = 64 * EPS * float(np.sum(np.abs(M)))",
        "    tol_d = 640 * EPS * float(np.sum(np.abs(M)))",
        "11.1's disc virtual-power tolerance 640·eps·Σ|M| instead of 64·eps", "11.1 tolerance"),
    _ro("g12-3-tol-10x", "group12.py", "                   1e3 * EPS * float(np.max(np.abs(direct_P))),",
        "                   1e4 * EPS * float(np.max(np.abs(direct_P))),",
        "12.3's qddP tolerance 1e4·eps·max|θ̈| instead of 1e3·eps", "12.3 tolerance"),
    _ro("g12-3-split-10x", "group12.py", '                       1e3 * EPS * scale, "1e3·eps·(90·max|qddA|',
        '                       1e4 * EPS * scale, "1e3·eps·(90·max|qddA|',
        "12.3's affine-split tolerance 1e4·eps·scale instead of 1e3·eps", "12.3 tolerance"),
]
CHECK_MUTANTS += [
    _m("located-band-10x", "registry.py", ("located=err * 10.0 > tol)", "located=err * 100.0 > tol)"),
       "a check names its largest error's place down to a hundredth of the tolerance (round-off's "
       "choice, machine-dependent) instead of a tenth", "report banding",
       own_tests=("tests/test_near_miss_harness.py",)),
]
CHECK_MUTANTS += [
    _m("xlsx-limit-10x", "xlsx_reader.py", ("MAX_UNCOMPRESSED = 64 << 20", "MAX_UNCOMPRESSED = 640 << 20"),
       "the reference .xlsx reader's inflation limit 640 MiB instead of 64 MiB", "xlsx total limit",
       own_tests=("tests/test_near_miss_harness.py",)),
    _m("xlsx-limit-per-member", "xlsx_reader.py",
       ("        declared = sum(i.file_size for i in z.infolist())",
        "        declared = max((i.file_size for i in z.infolist()), default=0)"),
       "the reference .xlsx reader's limit applied per member instead of in total",
       "xlsx total limit", own_tests=("tests/test_near_miss_harness.py",)),
]

# the port-side checks issue 30's earlier rounds left without a near miss (12.5's stability,
# equilibrium and OpenSim gate; 10.1's small-angle ratio; 15.1's closed forms, 36×36 roots,
# delayed equilibrium and sanity limits; 16.1's solver, small-perturbation and growth checks):
# tests/test_near_miss_port_side.py
_PS = ("tests/test_near_miss_port_side.py",)


def _ps(id, module, old, new, what, quantity):
    return _m(id, module, (old, new), what, quantity, own_tests=_PS)


CHECK_MUTANTS += [
    _ps("g125-constraint-10x", "group12.py",
        "check(\"max Re λ(Ji + Jd) + margin (the optimiser's constraint)\", mre + MARGIN, CTOL,",
        "check(\"max Re λ(Ji + Jd) + margin (the optimiser's constraint)\", mre + MARGIN, 10 * CTOL,",
        "12.5's stability constraint met to 10·ctol instead of ctol", "12.5 stability tolerance"),
    _ps("g125-roundoff-dropped", "group12.py", "    eig_err = float(kappa_crit * EPS * nJ)",
        "    eig_err = 0.0", "12.5's 'Re λ < 0 beyond round-off' without LAPACK's κ·eps·‖J‖₂",
        "12.5 stability tolerance"),
    _ps("g125-roundoff-10x", "group12.py", "    eig_err = float(kappa_crit * EPS * nJ)",
        "    eig_err = float(0.1 * kappa_crit * EPS * nJ)",
        "12.5's round-off bound of the critical eigenvalue 10× too small (κ·eps·‖J‖₂/10)",
        "12.5 stability tolerance"),
    _ps("g125-c4-step-dropped", "group12.py",
        "    unc = abs(mre_c4 - mre_c4_h) + float(kappa_crit * EPS * nJ)",
        "    unc = float(kappa_crit * EPS * nJ)",
        "12.5's central4 stability check without the step-change error |Δ(h, h/2)|",
        "12.5 central4 error"),
    _ps("g125-c4-lapack-dropped", "group12.py",
        "    unc = abs(mre_c4 - mre_c4_h) + float(kappa_crit * EPS * nJ)",
        "    unc = abs(mre_c4 - mre_c4_h)",
        "12.5's central4 stability check without LAPACK's κ·eps·‖J‖₂", "12.5 central4 error"),
    _ps("g125-eq-port-10x", "group12.py",
        "         float(np.max(np.abs(qdd) / s)), CTOL + rnd / float(s.min()),",
        "         float(np.max(np.abs(qdd) / s)), 10 * CTOL + rnd / float(s.min()),",
        "12.5's equilibrium (nonlinear model) to 10·ctol instead of ctol", "12.5 equilibrium tolerance"),
    _ps("g125-eq-port-rnd-10x", "group12.py",
        "    rnd = 1e3 * EPS * (90 * float(np.max(np.abs(c.Aeq)))",
        "    rnd = 1e4 * EPS * (90 * float(np.max(np.abs(c.Aeq)))",
        "12.5's equilibrium round-off term 1e4·eps·(…) instead of 12.3's 1e3·eps",
        "12.5 equilibrium tolerance"),
    _ps("g125-eq-ref-10x", "group12.py",
        "             CTOL + rnd_ref / float(s_ref.min()),",
        "             10 * CTOL + rnd_ref / float(s_ref.min()),",
        "12.5's equilibrium (reference Aeq, beq) to 10·ctol instead of ctol",
        "12.5 equilibrium tolerance"),
    _ps("g125-eq-ref-rnd-10x", "group12.py", "    rnd_ref = 16 * cond * EPS *",
        "    rnd_ref = 160 * cond * EPS *",
        "12.5's reference round-off term 160·cond·eps instead of 12.1's 16·cond·eps",
        "12.5 equilibrium tolerance"),
    _ps("g125-gate-one-side", "group12.py",
        "    viol = float(max(0.0, -a.min(), a.max() - 1.0))\n    return bool(viol <= CTOL and eq_ok",
        "    viol = float(max(0.0, a.max() - 1.0))\n    return bool(viol <= CTOL and eq_ok",
        "12.5's OpenSim gate ignores the lower bound (α < 0 reaches OpenSim)", "12.5 OpenSim gate"),
    _ps("g125-gate-bounds-10x", "group12.py", "    return bool(viol <= CTOL and eq_ok",
        "    return bool(viol <= 10 * CTOL and eq_ok",
        "12.5's OpenSim gate: bounds to 10·ctol instead of ctol", "12.5 OpenSim gate"),
    _ps("g125-gate-no-eq", "group12.py", "    return bool(viol <= CTOL and eq_ok and mre",
        "    return bool(viol <= CTOL and mre",
        "12.5's OpenSim gate ignores the equilibrium verdict", "12.5 OpenSim gate"),
    _ps("g125-gate-constraint-10x", "group12.py", "mre + MARGIN <= CTOL + fd_crit), viol",
        "mre + MARGIN <= 10 * CTOL + fd_crit), viol",
        "12.5's OpenSim gate: the stability constraint to 10·ctol instead of ctol",
        "12.5 OpenSim gate"),
    _ps("g125-gate-no-fd", "group12.py", "mre + MARGIN <= CTOL + fd_crit), viol",
        "mre + MARGIN <= CTOL), viol",
        "12.5's OpenSim gate without the forward-difference bound of the critical eigenvalue "
        "(a candidate's own Jacobian refused)", "12.5 OpenSim gate"),
    _ps("g10-1-small-bound-10x", "group10.py", "    bound = 0.5 * r2 + 16 * EPS",
        "    bound = 5.0 * r2 + 16 * EPS",
        "10.1's small-angle bound 5|r|² instead of ½|r|² (the BCH term doubled)",
        "10.1 small-angle ratio"),
    _ps("g10-1-small-floor-10x", "group10.py", "    bound = 0.5 * r2 + 16 * EPS",
        "    bound = 0.5 * r2 + 160 * EPS", "10.1's small-angle floor 160 eps instead of 16 eps",
        "10.1 small-angle ratio"),
    _ps("g15-rel-tol-10x", "group15.py", "REL_TOL = 1e-12", "REL_TOL = 1e-11",
        "15.1's closed-form tolerance 1e−11 instead of brentq's 1e−12", "15.1 closed-form tolerance"),
    _ps("g15-sys36-re-10x", "group15.py", "abs(top.real), 1e-9,", "abs(top.real), 1e-8,",
        "15.1's 36×36 root off the axis by 1e−8 1/s allowed instead of 1e−9", "15.1 36×36 root"),
    _ps("g15-sys36-omega-10x", "group15.py", "w, np.array([top.imag]), 1e-9,",
        "w, np.array([top.imag]), 1e-8,",
        "15.1's 36×36 ω_c vs Im s to 1e−8 relative instead of 1e−9", "15.1 36×36 root"),
    _ps("g15-sys36-range-10x", "group15.py", "SYS36_TAU_RANGE_S = (1e-3, 10.0)",
        "SYS36_TAU_RANGE_S = (1e-4, 100.0)", "15.1's 36×36 τm gate [0.1 ms, 100 s] instead of "
        "[1 ms, 10 s]", "15.1 36×36 gate"),
    _ps("g15-xbar-tol-10x", "group15.py", "XBAR_ACC_TOL = 1e-9", "XBAR_ACC_TOL = 1e-8",
        "the delayed equilibrium's |θ̈| allowed 1e−8 rad/s² instead of 1e−9",
        "delayed-equilibrium tolerance"),
    _ps("g15-xbar-rate-weight-10x", "group15.py", "1e3 * float(np.max(np.abs(xbar[18:])))",
        "1e2 * float(np.max(np.abs(xbar[18:])))",
        "the delayed equilibrium's θ̇̄ weighted 1e2 1/s instead of 1e3 (10× looser)",
        "delayed-equilibrium tolerance"),
    _ps("g15-sane-min-10x", "group15.py", "SANE_MIN_TAU_S = 0.01", "SANE_MIN_TAU_S = 0.001",
        "delay-margin sanity: τm ≥ 1 ms instead of 10 ms", "delay-input sanity"),
    _ps("g15-sane-singular-10x", "group15.py", "SANE_SINGULAR = 1e-8", "SANE_SINGULAR = 1e-7",
        "delay-margin sanity: σmin/σmax ≤ 1e−7 instead of 1e−8", "delay-input sanity"),
    _ps("g15-sane-phase-one-side", "group15.py",
        "    if not (0.0 <= wc * tm <= 2 * math.pi * (1 + 1e-12)):",
        "    if not (wc * tm <= 2 * math.pi * (1 + 1e-12)):",
        "delay-margin sanity: the phase ω_c·τm bounded above only (a negative phase passes)",
        "delay-input sanity"),
    _ps("g15-sane-phase-4pi", "group15.py",
        "    if not (0.0 <= wc * tm <= 2 * math.pi * (1 + 1e-12)):",
        "    if not (0.0 <= wc * tm <= 4 * math.pi * (1 + 1e-12)):",
        "delay-margin sanity: the phase up to 4π (the second crossing passes)", "delay-input sanity"),
    _ps("g16-safety-10x", "group16.py", "SAFETY = 10.0", "SAFETY = 100.0",
        "16.1's solver safety factor 100 instead of 10", "16.1 solver tolerance"),
    _ps("g16-rtol-10x", "group16.py", "    tol = SAFETY * (1e-6 + 1e-3 * 1.0)",
        "    tol = SAFETY * (1e-6 + 1e-2 * 1.0)",
        "16.1's scalar solver checks with RelTol 1e−2 instead of dde23's 1e−3", "16.1 solver tolerance"),
    _ps("g16-sys36-rtol-10x", "group16.py", "SAFETY * (1e-6 + 1e-3 * np.abs(X).max()),",
        "SAFETY * (1e-6 + 1e-2 * np.abs(X).max()),",
        "16.1's 36-state solver check with RelTol 1e−2 instead of 1e−3", "16.1 solver tolerance"),
    _ps("g16-lin-10x", "group16.py", '                       1e-3, "quadratic remainder',
        '                       1e-2, "quadratic remainder',
        "16.1's nonlinear-vs-linear response 1e−2 relative instead of 1e−3",
        "16.1 small-perturbation tolerance"),
    _ps("g16-odd-10x", "group16.py", '"linear DDE (quadratic remainder removed)", odd_err, 1e-4,',
        '"linear DDE (quadratic remainder removed)", odd_err, 1e-3,',
        "16.1's odd part vs the linear DDE 1e−3 instead of 1e−4", "16.1 small-perturbation tolerance"),
    _ps("g16-even-10x", "group16.py", "float(np.abs(even).max()) / scale, 1e-3,",
        "float(np.abs(even).max()) / scale, 1e-2,",
        "16.1's even part (oddness in δ) 1e−2 instead of 1e−3", "16.1 small-perturbation tolerance"),
    _ps("g16-fd-10x", "group16.py", "float(np.abs(linf - lin).max()) / scale, 1e-3,",
        "float(np.abs(linf - lin).max()) / scale, 1e-2,",
        "16.1's forward-difference linear prediction 1e−2 instead of 1e−3",
        "16.1 small-perturbation tolerance"),
    _ps("g16-growth-10x", "group16.py", "np.array([g0]), np.array([root]), 0.03,",
        "np.array([g0]), np.array([root]), 0.3,",
        "16.1's growth rate vs the rightmost root 30 % instead of 3 %", "16.1 growth tolerance"),
]

# the OpenSim reference tolerances (tasks 7.1, 9.2, 11.1; docs/opensim.md's agreement figures):
# tests/test_near_miss_opensim.py
_OS = ("tests/test_near_miss_opensim.py",)


def _os(id, module, old, new, what, quantity):
    return _m(id, module, (old, new), what, quantity, own_tests=_OS)


CHECK_MUTANTS += [
    _os("osim-tol-ml-10x", "opensim_paths.py", "TOL_ML = 500 * EPS", "TOL_ML = 5000 * EPS",
        "OpenSim path lengths within 5000·eps instead of 500·eps", "OpenSim ML tolerance"),
    _os("osim-tol-mv-10x", "opensim_paths.py", "TOL_MV = 3000 * EPS", "TOL_MV = 30000 * EPS",
        "OpenSim lengthening speeds within 3e4·eps instead of 3000·eps", "OpenSim MV tolerance"),
    _os("osim-kround-10x", "opensim_model.py", "K_ROUND = 64\n", "K_ROUND = 640\n",
        "OpenSim round-off budget 640·eps on the summed magnitudes instead of 64·eps",
        "OpenSim round-off tolerance"),
    _os("osim-fd-c-10x", "opensim_model.py", "FD_C_PER_K = 1e3", "FD_C_PER_K = 1e4",
        "disc-stiffness third-derivative bound 1e4·K instead of 1e3·K", "OpenSim stiffness tolerance"),
    _os("osim-fd-roundoff-10x", "opensim_model.py",
        "+ 2 * K_ROUND * EPS * fd_s / FD_H", "+ 20 * K_ROUND * EPS * fd_s / FD_H",
        "disc-stiffness difference's round-off term 20·64·eps·scale/h instead of 2·",
        "OpenSim stiffness tolerance"),
    _os("osim-acc-sqrt-10x", "opensim_model.py", "tol_r * np.sqrt(18)", "tol_r * np.sqrt(1800)",
        "θ̈ at rest in OpenSim: ‖Mm⁻¹‖₂·√1800 instead of √18 × the residual's tolerance",
        "OpenSim acceleration tolerance"),
    _os("osim-jr-terms-10x", "opensim_model.py", "JR_TERMS = 160", "JR_TERMS = 1672",
        "joint reactions: 2·(1672 + 8)·eps instead of 2·(160 + 8)·eps (10×)",
        "OpenSim joint-reaction tolerance"),
    _os("osim-jr-point-10x", "opensim_model.py", "p, 64 * EPS * 1.0,", "p, 640 * EPS * 1.0,",
        "the reaction's point within 640·eps·1 m instead of 64·eps", "OpenSim joint-reaction tolerance"),
]
CHECK_MUTANTS += [
    _ps("g122-eq-10x", "group12.py", "reference Aeq, beq)\", r_s, CTOL + rnd,",
        "reference Aeq, beq)\", r_s, 10 * CTOL + rnd,",
        "12.2's equilibrium premise to 10·ctol instead of ctol", "12.2 equilibrium tolerance"),
    _ps("g122-eq-rnd-10x", "group12.py",
        "    rnd = 16 * cond * EPS * (float(np.max(np.abs(Aeq_r)))",
        "    rnd = 160 * cond * EPS * (float(np.max(np.abs(Aeq_r)))",
        "12.2's equilibrium premise with 160·cond·eps round-off instead of 12.1's 16·cond·eps",
        "12.2 equilibrium tolerance"),
    _ps("g121-direct-10x", "group12.py", "float(np.max(np.abs(qdd))), resid + 1e3 * EPS * scale,",
        "float(np.max(np.abs(qdd))), resid + 1e4 * EPS * scale,",
        "12.1's direct equilibrium check 1e4·eps·(…) instead of 1e3·eps", "12.1 equilibrium tolerance"),
    _ps("g126-hand-10x", "group12.py", "HAND_POWER, 8 * EPS * HAND_POWER,",
        "HAND_POWER, 80 * EPS * HAND_POWER,", "12.6's hand-case power to 80 ulp instead of 8",
        "12.6 hand tolerance"),
    _ps("g126-masses-10x", "group12.py", "masses, m_ref, 40 * EPS, \"relative",
        "masses, m_ref, 400 * EPS, \"relative", "12.6's muscle masses to 400 eps instead of 40",
        "12.6 mass tolerance"),
    _ps("g15-margin-10x", "group15.py", "                 max(mre + 1e-6, 0.0), 1e-6,",
        "                 max(mre + 1e-6, 0.0), 1e-5,",
        "15.1's stability-margin premise to 1e−5 instead of the constraint tolerance 1e−6",
        "15.1 margin premise"),
]
CHECK_MUTANTS += [
    _os("osim-eig-lapack-10x", "opensim_stability.py", "    tol = first + kappa * 72 * EPS * nJ",
        "    tol = first + kappa * 720 * EPS * nJ",
        "12.5's OpenSim eigenvalue tolerance with 720·eps·κ‖J‖_F instead of two eig calls' 72",
        "OpenSim eigenvalue tolerance"),
    _os("osim-eig-one-engine", "opensim_stability.py", "    E = np.abs(E_port) + np.abs(E_osim)",
        "    E = np.abs(E_port)",
        "12.5's OpenSim eigenvalue tolerance from the port's Jacobian error only (OpenSim's ignored)",
        "OpenSim eigenvalue tolerance"),
    _os("osim-rate-amp-10x", "opensim_stability.py",
        "        tol = 2 * abs(r - r_half) + abs(r_coarse - r)",
        "        tol = 20 * abs(r - r_half) + abs(r_coarse - r)",
        "12.5's OpenSim growth rate: the amplitude term 20·|r(A) − r(A/2)| instead of 2·",
        "OpenSim growth-rate tolerance"),
    _os("osim-rate-acc-10x", "opensim_stability.py",
        "        tol = 2 * abs(r - r_half) + abs(r_coarse - r)",
        "        tol = 2 * abs(r - r_half) + 10 * abs(r_coarse - r)",
        "12.5's OpenSim growth rate: the integrator term 10× (10·|r(1e−4) − r(1e−5)|)",
        "OpenSim growth-rate tolerance"),
    _os("osim-stands-10x", "opensim_stability.py",
        "bool(qmax.max() <= 2 * A and len(qmax) == len(SIM_TIMES)),",
        "bool(qmax.max() <= 20 * A and len(qmax) == len(SIM_TIMES)),",
        "12.5: the default export 'stands' in OpenSim up to 20 × the perturbation instead of 2 ×",
        "OpenSim stands limit"),
    _os("osim-falls-10x", "opensim_stability.py", "bool(qmax[-1] >= 10 * A),",
        "bool(qmax[-1] >= 1 * A),",
        "12.5: the intrinsic export 'falls' in OpenSim at 1 × the perturbation instead of 10 ×",
        "OpenSim falls limit"),
]
CHECK_MUTANTS += [
    _m("namelength-off-by-one", "harness/oracle.py",
       ("    if len(s) > MATLAB_NAMELENGTHMAX:", "    if len(s) > MATLAB_NAMELENGTHMAX + 1:"),
       "a 64-character MATLAB array name let through (namelengthmax is 63)", "MATLAB name limit",
       own_tests=("tests/test_near_miss_harness.py",)),
]

# the bands only slow-marked tests saw (issue 30, last round): 15.1's singular band, first-order
# crossing bands, τm band, bracket, root/ω_c/Δ-singular tolerances, the max Re λ band; 12.2's
# "stable" check; 12.4's secondary checks; 16.1's pipeline bands — tests/test_near_miss_bands.py
_BD = ("tests/test_near_miss_bands.py",)


def _bd(id, module, old, new, what, quantity):
    return _m(id, module, (old, new), what, quantity, own_tests=_BD)


CHECK_MUTANTS += [
    _bd("g15-singular-floor-n2", "group15.py", "    floor = n * np.finfo(float).eps",
        "    floor = n * n * np.finfo(float).eps",
        "15.1's singular band with the floor n²·eps instead of n·eps", "15.1 singular band"),
    _bd("g15-singular-floor-10x", "group15.py", "    floor = n * np.finfo(float).eps",
        "    floor = 10 * n * np.finfo(float).eps",
        "15.1's singular band with the floor 10·n·eps", "15.1 singular band"),
    _bd("g15-sens-axis", "group15.py",
        "    dsJ = float(np.abs(w) @ (Ei + Ed)) * float(np.abs(v).sum())",
        "    dsJ = float(np.abs(v) @ (Ei + Ed)) * float(np.abs(w).sum())",
        "15.1's first-order band with the row errors weighted by the right null vector (rows and "
        "columns swapped)", "15.1 crossing bands"),
    _bd("g15-sens-c-dropped", "group15.py", " / max(abs(c), 1e-300)", "",
        "15.1's first-order band without the 1/|wᴴ(I + τJd e^(−sτ))v| factor", "15.1 crossing bands"),
    _bd("g15-sens-omega-term-dropped", "group15.py",
        "    band_omega = dsJ + abs(ds_tau) * band_tau", "    band_omega = dsJ",
        "15.1's first-order ω band without |∂s/∂τ|·δτ", "15.1 crossing bands"),
    _bd("g15-tau-band-10x", "group15.py", "    band_t = 4 * spread_t + 1e-9 * tr",
        "    band_t = 40 * spread_t + 1e-9 * tr",
        "15.1's τm band 40 × the twins' spread instead of 4 ×", "15.1 τm band"),
    _bd("g15-tau-band-brentq-10x", "group15.py", "    band_t = 4 * spread_t + 1e-9 * tr",
        "    band_t = 4 * spread_t + 1e-8 * tr",
        "15.1's τm band with brentq's term 1e−8 relative instead of 1e−9", "15.1 τm band"),
    _bd("g15-bracket-floor-10x", "group15.py", "min(0.5, max(0.01, 2 * band_t / tr))",
        "min(0.5, max(0.1, 2 * band_t / tr))",
        "15.1's pseudospectral bracket at least 10 % instead of 1 %", "15.1 bracket"),
    _bd("g15-bracket-factor-10x", "group15.py", "min(0.5, max(0.01, 2 * band_t / tr))",
        "min(0.5, max(0.01, 20 * band_t / tr))",
        "15.1's pseudospectral bracket 20 × the relative τm band instead of 2 ×", "15.1 bracket"),
    _bd("g15-root-re-band-dropped", "group15.py",
        '    tol_re = abs(sens["dre_dtau"]) * band_t + 1e-9', "    tol_re = 1e-9",
        "15.1's |Re s| tolerance without |Re ∂s/∂τ|·(τm band) (a candidate inside its band "
        "refused)", "15.1 root tolerance"),
    _bd("g15-root-re-floor-10x", "group15.py",
        '    tol_re = abs(sens["dre_dtau"]) * band_t + 1e-9',
        '    tol_re = abs(sens["dre_dtau"]) * band_t + 1e-8',
        "15.1's |Re s| tolerance with Newton's floor 1e−8 instead of 1e−9", "15.1 root tolerance"),
    _bd("g15-omega-floor-10x", "group15.py", "    tol_w = max(1e-3, band)",
        "    tol_w = max(1e-2, band)", "15.1's ω_c tolerance floored at 1e−2 instead of 1e−3",
        "15.1 ω_c tolerance"),
    _bd("g15-omega-spread-10x", "group15.py", "    band_w = 4 * spread_w",
        "    band_w = 40 * spread_w", "15.1's ω band 40 × the twins' spread of ω_c instead of 4 ×",
        "15.1 ω_c tolerance"),
    _bd("g15-omega-ds-dropped", "group15.py",
        '    band_w = 4 * spread_w + abs(complex(sens["ds_tau"])) * band_t',
        "    band_w = 4 * spread_w", "15.1's ω band without |∂s/∂τ|·(τm band)",
        "15.1 ω_c tolerance"),
    _bd("g15-singular-tol-dJ-dropped", "group15.py", "    tol_s = 1e-12 + (dJ + ",
        "    tol_s = 1e-12 + (0.0 + ",
        "15.1's Δ-singular tolerance without the Jacobian round-off √n‖E‖₂", "15.1 Δ singular"),
    _bd("g15-singular-tol-floor-10x", "group15.py", "    tol_s = 1e-12 + (dJ + ",
        "    tol_s = 1e-11 + (dJ + ", "15.1's Δ-singular tolerance floored at 1e−11 instead of "
        "1e−12", "15.1 Δ singular"),
    _bd("g15-singular-tol-sigma-dropped", "group15.py",
        "                     + wc * float(np.linalg.norm(Jd, 2)) * band_t) / sens[\"sigma_max\"]",
        "                     + wc * float(np.linalg.norm(Jd, 2)) * band_t)",
        "15.1's Δ-singular tolerance not divided by σmax (absolute instead of relative)",
        "15.1 Δ singular"),
    _bd("g15-max-re-10x", "group15.py", "f\"candidate's α ({where})\", abs(mre - mre_ref), band_mre,",
        "f\"candidate's α ({where})\", abs(mre - mre_ref), 10 * band_mre,",
        "15.1's max Re eig vs the reference's within 10 × its band", "15.1 max Re λ band"),
    _bd("g12-twin-band-10x", "group12.py", "    band = 4 * max(abs(t - mre) for t in tw)",
        "    band = 40 * max(abs(t - mre) for t in tw)",
        "the max Re λ band (12.2's stable, 15.1's max Re eig) 40 × the twins' spread instead of 4 ×",
        "max Re λ band"),
    _bd("g12-twin-band-kappa2", "group12.py", "+ float(kappa[0] * 64 * EPS * np.linalg.norm(J, 2))",
        "+ float(kappa[0] ** 2 * 64 * EPS * np.linalg.norm(J, 2))",
        "the max Re λ band's LAPACK term with κ² instead of κ", "max Re λ band"),
    _bd("g12-twin-band-lapack-dropped", "group12.py",
        "+ float(kappa[0] * 64 * EPS * np.linalg.norm(J, 2))", "+ 0.0",
        "the max Re λ band without LAPACK's κ·64·eps·‖J‖₂", "max Re λ band"),
    _bd("g12-stable-ctol-10x", "group12.py", "mre + MARGIN, CTOL + band,",
        "mre + MARGIN, 10 * CTOL + band,", "12.2's stable check to 10·ctol + band instead of ctol",
        "12.2 stable"),
    _bd("g12-stable-band-dropped", "group12.py", "mre + MARGIN, CTOL + band,",
        "mre + MARGIN, CTOL,", "12.2's stable check without the round-off band (another "
        "implementation's optimum refused)", "12.2 stable"),
    _bd("g124-fwd-10x", "group12.py", "err_legacy, 2 * predicted,", "err_legacy, 20 * predicted,",
        "12.4's forward vs central4 within 20 × the error model instead of 2 ×", "12.4 secondary"),
    _bd("g124-roundoff-10x", "group12.py", "+ 8 * EPS * fmag / FD_STEP_RAD",
        "+ 80 * EPS * fmag / FD_STEP_RAD", "12.4's error model with the round-off 80·eps|f|/δ",
        "12.4 secondary"),
    _bd("g124-slope-10x", "group12.py", "abs(slope - 1.0), 0.1,", "abs(slope - 1.0), 1.0,",
        "12.4's forward-difference slope 1 ± 1 instead of 1 ± 0.1", "12.4 secondary"),
    _bd("g124-c4-10x", "group12.py", "ref_err, 1e-2 * err_legacy,", "ref_err, 1e-1 * err_legacy,",
        "12.4's central4 self-consistency to 1e−1 of the forward error instead of 1e−2",
        "12.4 secondary"),
    _bd("g124-damp-10x", "group12.py", "damp_c4, damp, 1e-9 * float(np.max(np.abs(damp))),",
        "damp_c4, damp, 1e-8 * float(np.max(np.abs(damp))),",
        "12.4's damping block to 1e−8 relative instead of 1e−9", "12.4 secondary"),
    _bd("g16-pipe-rtol-dropped", "group16.py",
        "    e = SAFETY * (PIPE_ATOL + PIPE_RTOL * float(np.abs(dev).max()))",
        "    e = SAFETY * (PIPE_ATOL + PIPE_RTOL)",
        "16.1's pipeline state error with RelTol not scaled by max|x|", "16.1 D bound"),
    _bd("g16-pipe-safety-10x", "group16.py",
        "    e = SAFETY * (PIPE_ATOL + PIPE_RTOL * float(np.abs(dev).max()))",
        "    e = 10 * SAFETY * (PIPE_ATOL + PIPE_RTOL * float(np.abs(dev).max()))",
        "16.1's pipeline state error 100·(AbsTol + RelTol·max|x|) instead of 10·", "16.1 D bound"),
    _bd("g16-dbound-term-dropped", "group16.py",
        "(1.0 / m + np.abs(dev[keep]) / m**2) ** 2", "(1.0 / m) ** 2",
        "16.1's D bound without the time mean's error |dev|·δm/m²", "16.1 D bound"),
    _bd("g16-pipe-D-tol-10x", "group16.py", "max |ΔD|/bound\", ratio, 1.0,",
        "max |ΔD|/bound\", ratio, 10.0,", "16.1's pipeline D within 10 × its bound", "16.1 D bound"),
    _bd("g16-envelope-band-10x", "group16.py", "    return slope, float(np.abs(wts) @ (bi / Di)), ti",
        "    return slope, 10 * float(np.abs(wts) @ (bi / Di)), ti",
        "16.1's envelope-slope band 10 × the propagated D bound", "16.1 slope band"),
]
