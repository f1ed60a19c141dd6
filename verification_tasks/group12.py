"""Group 12 — optimisation procedure (docs/model.md §8; optimize.m, spineaccA.m, spineaccP.m).

Tasks 12.1, 12.3, 12.4 (this block): constraints, the affine split of the accelerations, the
finite-difference Jacobians. The thesis model (normal lordosis, 200 N) with q = 20, b = 2
(docs/model.md §11) at the reference state x̄ = 0. Tasks 12.2, 12.5, 12.6 are added below by their owner.
"""
from __future__ import annotations

import numpy as np

from .legacy_fixtures import pinocchio_chain as pc
from spine_ref.physics.costfun import costfun
from spine_ref.analysis.jacobians import jacobian_pieces
from spine_ref.analysis.optimality import KKT_REL_TOL, SAME_OPTIMUM_REL, kkt_residual
from spine_ref.analysis.optimize import optimize
from spine_ref.pipeline.spine_main import Scenario, build_problem
from spine_ref.physics.spineacc import affine_split, constraints, state_derivative

from .group03 import HAND_ROW
from .references import opensim_stability, spec_constants, trunk_rhs
from .references.hand_costfun import HAND_ALPHA, HAND_MASSES, HAND_POWER
from .references.spec_constants import FD_STEP_RAD
from .registry import check, check_bool, compare, task

EPS = np.finfo(float).eps
Q_GAIN, B_GAIN = 20.0, 2.0          # docs/model.md §11
SEED_12 = 1212
THESIS_LOAD_N = 200.0               # docs/model.md §11


def _thesis(ctx):
    return ctx.thesis_model("normal_58.1", 200.0)


# =============================================================================================
# 12.1 — Aeq, beq, A, B
def _cs_dML(model):
    """∂ML/∂θ (90, 18) at θ = 0 by complex step of the independent legacy chain along the text
    paths (by muscle name)."""
    return trunk_rhs.muscle_lengths_and_arms(model.params, model.names, np.zeros(18))[1]


def _cs_load_Q(model, load_N=THESIS_LOAD_N):
    """Generalised force of the thesis load at θ = 0: the hand-typed T4 row of task 3.1
    (group03.HAND_ROW), a ``load_N`` dead load (docs/model.md §4, §11), by complex step."""
    return trunk_rhs.load_Q(model.params, np.zeros(18), [HAND_ROW], [load_N], ["dead"])


def _reference_12(ctx, case="normal_58.1", load_N=THESIS_LOAD_N):
    """Independent Aeq, beq at x̄: Pinocchio Mm and Gm, complex-step moment arms and load work.
    At x̄ the disc angles and rates are exactly zero (no disc moment) and θ̇ = 0 (no Coriolis);
    the muscle tension per unit activation is fmax (ML = x0, MV = 0), typed from docs/model.md §7 as
    46 N/cm² × the text-transcription PCSA (never the port's ``fmax_N``)."""
    def build():
        m = ctx.thesis_model(case, load_N)
        Mm = pc.mass_matrix(np.zeros(18), m.params)
        G = pc.gravity(np.zeros(18), m.params)
        dML = _cs_dML(m)
        fmax = spec_constants.fmax_N(m.names)
        Aeq = np.linalg.solve(Mm, -(dML * fmax[:, None]).T)
        beq = -np.linalg.solve(Mm, _cs_load_Q(m, load_N) - G)
        return Aeq, beq, np.linalg.cond(Mm), dML
    return ctx.memo(("group12", "reference", case, float(load_N)), build)


def _equilibrium_alpha(Aeq, beq):
    """A feasible α ∈ [0, 1]^90 with Aeq·α = beq: bounded least squares (scipy lsq_linear; the
    optimiser proper is spine_ref.analysis.optimize). Returns α and the residual norm."""
    from scipy.optimize import lsq_linear
    s = 1.0 / np.max(np.abs(Aeq), axis=1)                       # row scaling
    res = lsq_linear(Aeq * s[:, None], beq * s, bounds=(0.0, 1.0), tol=1e-14, lsmr_tol="auto",
                     max_iter=5000)
    return res.x, float(np.max(np.abs(Aeq @ res.x - beq)))


@task("12.1", reference="Pinocchio Mm, Gm with complex-step moment arms and load work at x̄; "
      "direct nonlinear evaluation of θ̈ at an equilibrium α", kind="independent implementation")
def outputs_12_1(ctx):
    c = constraints(_thesis(ctx), Q_GAIN, B_GAIN)
    return {"Aeq": c.Aeq, "beq": c.beq, "A": c.A, "B": c.B}


@outputs_12_1.checks
def checks_12_1(ctx, out):
    m = _thesis(ctx)
    Aeq_ref, beq_ref, cond, _ = _reference_12(ctx)
    # solve of an 18×18 system with cond(Mm): relative error ≲ cond·eps; 16× margin for the
    # different factorisations and right-hand sides rounded at ≈ 1e−16 relative
    tolA = 16 * cond * EPS * float(np.max(np.abs(Aeq_ref)))
    tolb = 16 * cond * EPS * float(np.max(np.abs(beq_ref)))
    Aeq, beq = np.asarray(out["Aeq"], float), np.asarray(out["beq"], float)
    usable = (Aeq.shape == Aeq_ref.shape and beq.shape == beq_ref.shape
              and bool(np.all(np.isfinite(Aeq))) and bool(np.all(np.isfinite(beq)))
              and bool(np.all(np.max(np.abs(Aeq), axis=1) > 0)))
    if usable:
        alpha, resid = _equilibrium_alpha(Aeq, beq)
        qdd = state_derivative(m, np.zeros(36), alpha, Q_GAIN, B_GAIN)[18:]
        scale = float(np.max(np.abs(Aeq)) * np.sum(alpha) + np.max(np.abs(beq)))
        direct = check("θ̈ = 0 at x̄ for the equilibrium α (direct state_derivative)",
                       float(np.max(np.abs(qdd))), resid + 1e3 * EPS * scale,
                       "least-squares residual |Aeq·α − beq| plus 1e3·eps·(max|Aeq|·Σα + max|beq|) "
                       "(cancellation of ≈ 90 muscle terms)",
                       detail=f"equilibrium residual {resid:.3g} rad/s², Σα = {np.sum(alpha):.4g}")
    else:
        direct = check_bool("θ̈ = 0 at x̄ for the equilibrium α (direct state_derivative)", False,
                            detail="not run: Aeq has a zero row (no activation moves that "
                                   "coordinate) or non-finite entries")
    return [
        compare("Aeq vs Pinocchio/complex-step reference", Aeq, Aeq_ref, tolA,
                f"16·cond(Mm)·eps·max|Aeq|, cond(Mm) = {cond:.3g}"),
        compare("beq vs Pinocchio/complex-step reference", beq, beq_ref, tolb,
                f"16·cond(Mm)·eps·max|beq|, cond(Mm) = {cond:.3g}"),
        direct,
        check_bool("A = −I", bool(np.array_equal(out["A"], -np.eye(m.n_muscles)))),
        check_bool("B = 0", bool(np.array_equal(out["B"], np.zeros(m.n_muscles)))),
    ]


# =============================================================================================
# 12.3 — qddP, qddA
def states_12_3(ctx):
    rng = np.random.default_rng(SEED_12)
    return np.vstack([np.zeros(36), ctx.stateo, rng.uniform(-0.3, 0.3, (3, 36))])


@task("12.3", reference="direct nonlinear evaluation of θ̈(α) (state_derivative) at random α and "
      "states", kind="identity/property")
def outputs_12_3(ctx):
    sp = affine_split(_thesis(ctx), states_12_3(ctx), Q_GAIN, B_GAIN)
    return {"qddP": sp.qddP, "qddA": sp.qddA}


@outputs_12_3.checks
def checks_12_3(ctx, out):
    m = _thesis(ctx)
    X = states_12_3(ctx)
    rng = np.random.default_rng(SEED_12 + 1)
    alphas = rng.uniform(0.0, 1.0, (4, m.n_muscles))
    qddP, qddA = np.asarray(out["qddP"]), np.asarray(out["qddA"])
    direct_P = state_derivative(m, X, np.zeros(m.n_muscles), Q_GAIN, B_GAIN)[:, 18:]
    res = [compare("qddP vs θ̈(α = 0)", qddP, direct_P,
                   1e3 * EPS * float(np.max(np.abs(direct_P))),
                   "1e3·eps·max|θ̈|: two summation orders of the same ≈ 50-term sums, solved with "
                   "cond(Mm) ≲ 1e5 amplification kept below 1e3 by the common factorisation")]
    pred = qddP[None] + np.einsum("sim,am->asi", qddA, alphas)
    direct = np.stack([state_derivative(m, X, a, Q_GAIN, B_GAIN)[:, 18:] for a in alphas])
    scale = float(np.max(np.abs(qddA)) * m.n_muscles + np.max(np.abs(qddP)))
    res.append(compare("qddP + Σα·qddA vs θ̈(α) (4 random α × 5 states)", pred, direct,
                       1e3 * EPS * scale, "1e3·eps·(90·max|qddA| + max|qddP|): cancellation "
                       "among ≈ 90 muscle terms of size max|qddA|"))
    return res


# =============================================================================================
# 12.4 — Jacobians (reflex gains zero)
FD_FACTORS = (10.0, 100.0, 1000.0)   # steps 1e−4°, 1e−3°, 1e−2° for the slope check


@task("12.4", reference="Richardson-extrapolated central differences (O(h⁴)), the analytic "
      "damping block, and the error-vs-step slope of forward differences", kind="identity/property")
def outputs_12_4(ctx):
    jp = jacobian_pieces(_thesis(ctx), Q_GAIN, B_GAIN, method="forward")
    return {"Jp": jp.J0, "Ja": jp.Ja}


@outputs_12_4.checks
def checks_12_4(ctx, out):
    """Reference side: the step is docs/model.md §8's 1e−5° typed here (FD_STEP_RAD), never the port's
    LEGACY_STEP; the damping block uses fmax = 46·PCSA (text), x0 and ∂ML/∂θ of the legacy chain
    (complex step); the central4 reference is the port's Richardson method (another method of the
    code under test), so it is itself checked against the analytic damping block and by step
    halving."""
    m = _thesis(ctx)
    ref = ctx.memo(("group12", "central4"),
                   lambda: jacobian_pieces(m, Q_GAIN, B_GAIN, method="central4"))
    ref2 = jacobian_pieces(m, Q_GAIN, B_GAIN, method="central4", step=ref.step / 2)
    Jp, Ja = np.asarray(out["Jp"]), np.asarray(out["Ja"])
    # analytic damping block of Ja at x̄: ∂θ̈/∂θ̇ = −Mm⁻¹ fmax (b/x0) g gᵀ, g = ∂ML/∂θ
    Mm = pc.mass_matrix(np.zeros(18), m.params)
    g = _reference_12(ctx)[3]
    x0 = spec_constants.rest_lengths(m.params, m.names)
    fmax = spec_constants.fmax_N(m.names)
    damp = -np.linalg.solve(Mm[None], (fmax * B_GAIN / x0)[:, None, None]
                            * g[:, :, None] * g[:, None, :])
    errs, steps = [], []
    for f in FD_FACTORS:
        j = jacobian_pieces(m, Q_GAIN, B_GAIN, method="forward", step=FD_STEP_RAD * f)
        errs.append(max(np.max(np.abs(j.J0 - ref.J0)), np.max(np.abs(j.Ja - ref.Ja))))
        steps.append(FD_STEP_RAD * f)
    err_legacy = max(float(np.max(np.abs(Jp - ref.J0))), float(np.max(np.abs(Ja - ref.Ja))))
    fmag = float(max(np.max(np.abs(ref.qddA)), np.max(np.abs(ref.qddP))))
    ref_err = max(float(np.max(np.abs(ref2.J0 - ref.J0))), float(np.max(np.abs(ref2.Ja - ref.Ja))))
    # the forward difference re-formed here with the step of docs/model.md §8 from θ̈ at x̄ and x̄ + δe_k
    # (affine_split, checked by 12.3): names the step itself
    X = np.vstack([np.zeros(36), FD_STEP_RAD * np.eye(36)])
    sp = affine_split(m, X, Q_GAIN, B_GAIN)
    dP = ((sp.qddP[1:] - sp.qddP[0]) / FD_STEP_RAD).T                       # (18, 36)
    dA = np.moveaxis((sp.qddA[1:] - sp.qddA[0]) / FD_STEP_RAD, 0, -1)        # (18, 90, 36)
    fd_err = max(float(np.max(np.abs(Jp[18:] - dP))),
                 float(np.max(np.abs(Ja[:, 18:, :] - np.moveaxis(dA, 1, 0)))))
    fd_tol = 64 * EPS * fmag / FD_STEP_RAD
    return [fd_step_check(fd_err, fd_tol, fmag)] + jacobian_secondary_checks(
        err_legacy, errs, steps, fmag, ref_err, float(np.max(np.abs(ref.Ja))),
        ref.Ja[:, 18:, 18:], damp)


def fd_step_check(fd_err, fd_tol, fmag):
    """12.4's check that the forward difference uses docs/model.md §8's step."""
    return check("forward difference uses the step of docs/model.md §8 1e−5° = 1.745e−7 rad: Jp, "
                 "Ja vs (θ̈(x̄ + δe_k) − θ̈(x̄))/δ re-formed with δ typed from docs/model.md §8",
                 fd_err, fd_tol,
                 "64·eps·max|θ̈|/δ: the same difference quotient, the two θ̈ values rounded at a "
                 "few eps·max|θ̈| each in another batch (a 10× wrong step changes entries by ≈ "
                 "δ|f''|/2 ≫)",
                 detail=f"δ = {FD_STEP_RAD:.6g} rad, max|θ̈| = {fmag:.3g} rad/s²")


def jacobian_secondary_checks(err_legacy, errs, steps, fmag, ref_err, jmax, damp_c4,
                              damp) -> list:
    """12.4's secondary checks: the forward difference (step FD_STEP_RAD) vs the central4
    reference, error ``err_legacy``, within 2× the error model (below) from the errors ``errs`` at
    the larger ``steps`` and max|θ̈| ``fmag``; the log–log slope of ``errs`` vs ``steps`` 1 ± 0.1;
    central4's self-consistency ``ref_err`` (h vs h/2) ≤ 1e−2·err_legacy; central4's damping
    block ``damp_c4`` vs the analytic ``damp`` to 1e−9 of max|damp| (``jmax`` = max|Ja|, detail)."""
    slope = float(np.polyfit(np.log(steps), np.log(errs), 1)[0])
    # forward-difference error model: truncation δ·|f''|/2 (linear in δ, fitted from the larger
    # steps: errs[0]·δ/δ0) + round-off ≈ eps·|f|/δ (|f| = max|qddA|·1, per unit activation)
    predicted = errs[0] * FD_STEP_RAD / steps[0] + 8 * EPS * fmag / FD_STEP_RAD
    return [
        check("forward (1e−5°) vs central4 reference, Jp and Ja", err_legacy, 2 * predicted,
              "2× the forward-difference error model δ|f''|/2 + 8·eps|f|/δ (|f''| fitted at 1e−4°, "
              "δ typed from docs/model.md §8)",
              detail=f"max|J| = {jmax:.3g}; errors at steps "
              + ", ".join(f"{np.rad2deg(s):.0e}°: {e:.3g}" for s, e in zip(steps, errs))),
        check("log–log slope of the forward-difference error vs step (1e−4°…1e−2°)",
              abs(slope - 1.0), 0.1, "forward differences are first order: slope 1 ± 0.1",
              detail=f"slope {slope:.4f}"),
        check("central4 reference self-consistency (h vs h/2)", ref_err, 1e-2 * err_legacy,
              "the reference must be ≥ 100× more accurate than the legacy forward difference"),
        compare("central4 Ja damping block vs analytic −Mm⁻¹ fmax (b/x0) g gᵀ (fmax = 46·PCSA, "
                "x0 and g = ∂ML/∂θ of the legacy chain)",
                damp_c4, damp, 1e-9 * float(np.max(np.abs(damp))),
                "Richardson O(h⁴) ≈ 1e−12 relative plus cond(Mm)·eps ≈ 1e−11 relative; 1e−9 "
                "relative leaves margin"),
    ]


# =============================================================================================
# Tasks 12.2, 12.5, 12.6 — the optimum itself (docs/model.md §8, §11). Candidate = the port's optimum of
# the thesis scenario (spine_main.build_problem + optimize, 5 seeded starts, SLSQP); the
# reference side recomputes what it needs without the optimiser.
CTOL = 1e-6          # fmincon ConstraintTolerance default = optimize's acceptance tolerance
MARGIN = 1e-6        # Scenario().margin = nlcon.DEFAULT_MARGIN, 1/s
CASES_12_2 = (("normal_58.1", 200.0), ("normal_58.1", 0.0), ("hypolordosis_32.1", 200.0),
              ("hyperlordosis_84.1", 200.0))
MUSCLE_DENSITY_REF = spec_constants.MUSCLE_DENSITY_KG_M3  # kg/m³, ASSUMPTIONS


def thesis_optimum(ctx, case: str = "normal_58.1", load_N: float = 200.0) -> dict:
    """The port's optimum of the docs/model.md §11 scenario (q = 20, b = 2, Gp = 10, Gd = 0, 5 starts,
    seed 0) for a lordosis case and load, shared across tasks through
    ``ctx.memo(("thesis_optimum", case, load_N))``. Returns a dict: model, scenario, problem,
    pieces (forward-difference JacobianPieces the optimiser saw), result (OptimizationResult)."""
    def build():
        model = ctx.thesis_model(case, load_N)
        sc = Scenario(case=case, load_N=load_N)
        problem, pieces = build_problem(model, sc)
        res = optimize(problem, n_starts=sc.n_starts, seed=sc.seed, margin=sc.margin)
        return {"model": model, "scenario": sc, "problem": problem, "pieces": pieces,
                "result": res}
    return ctx.memo(("thesis_optimum", case, load_N), build)


def _key(case, load):
    return f"{case}_{load:g}N"


def _sorted_eigs(J):
    lam = np.linalg.eigvals(J)
    return lam[np.lexsort((-lam.imag, -lam.real))]


def _eig_condition(J):
    """Eigenvalues of J sorted by descending real part (ties: descending imag) and their
    condition numbers κ_i = 1/|w_iᴴ v_i| (unit left/right vectors, scipy.linalg.eig)."""
    import scipy.linalg
    lam, vl, vr = scipy.linalg.eig(J, left=True, right=True)
    order = np.lexsort((-lam.imag, -lam.real))
    lam, vl, vr = lam[order], vl[:, order], vr[:, order]
    kappa = 1.0 / np.abs(np.einsum("ai,ai->i", vl.conj(), vr))
    return lam, kappa, vl, vr


# =============================================================================================
# 12.2 — all optimal activations in [0, 1]
@task("12.2", reference="direct inspection of α* against the bounds (exact), at four scenarios "
      "(thesis 200 N, unloaded 0 N, hypo 32.1°, hyper 84.1° with 200 N); equilibrium re-checked "
      "with the Pinocchio/complex-step Aeq, beq; stability from the reference's J(α); power by "
      "the written-out sum against the reference optimum's; KKT residual",
      kind="identity/property")
def outputs_12_2(ctx):
    out = {}
    for case, load in CASES_12_2:
        r = thesis_optimum(ctx, case, load)["result"]
        out["alpha_" + _key(case, load)] = (np.full(90, np.nan) if r.alpha is None
                                            else np.asarray(r.alpha))
    return out


def bound_check(k: str, a) -> tuple:
    """(violation, check) of 12.2's bounds for scenario key ``k``: max(−min α, max α − 1, 0)
    against the acceptance tolerance ctol."""
    viol = float(max(0.0, -a.min(), a.max() - 1.0))
    return viol, check(
        f"{k}: bound violation max(−min α, max α − 1, 0)", viol, CTOL,
        "the acceptance tolerance 1e-6 (fmincon's ConstraintTolerance, applied to the bounds "
        "by the port's evaluate_point too): what 'in [0, 1]' means for any optimiser — "
        "IPOPT relaxes bounds by 1e-8, an SQP may overshoot by round-off; the port's SLSQP "
        "projects onto the bounds (np.clip), so its violation is 0 (in the detail)",
        detail=f"min α = {a.min():.17g}, max α = {a.max():.17g}; "
               f"{int(np.sum(a == 0))} at exactly 0, {int(np.sum(a == 1))} at exactly 1")


def equilibrium_check_12_2(ctx, case, load, a):
    """12.2's premise at scenario (case, load): α (90,) is an equilibrium — the row-scaled
    residual max_i |Aeq_i·α − beq_i| / s_i (s_i = max_j |Aeq_ij|) with the reference side's Aeq,
    beq (Pinocchio, complex-step arms, fmax = 46·PCSA) within the optimiser's constraint
    tolerance CTOL plus the reference's own error 16·cond(Mm)·eps·(max|Aeq|·Σα + max|beq|) /
    min s_i (12.1's bound)."""
    Aeq_r, beq_r, cond, _ = _reference_12(ctx, case, load)
    s = np.max(np.abs(Aeq_r), axis=1)
    r_s = float(np.max(np.abs(Aeq_r @ a - beq_r) / s))
    rnd = 16 * cond * EPS * (float(np.max(np.abs(Aeq_r))) * float(np.sum(a))
                             + float(np.max(np.abs(beq_r)))) / float(s.min())
    return check(f"{_key(case, load)}: α* satisfies the equilibrium (row-scaled residual, "
                 f"reference Aeq, beq)", r_s, CTOL + rnd,
                 "optimiser's constraint tolerance 1e-6 on max_i |Aeq_i·α − beq_i| / "
                 "max_j |Aeq_ij| (fmincon ConstraintTolerance), plus the reference's "
                 "16·cond(Mm)·eps·(max|Aeq|·Σα + max|beq|) / min s_i",
                 detail=f"Σα = {a.sum():.6g}")


@outputs_12_2.checks
def checks_12_2(ctx, out):
    res = []
    for case, load in CASES_12_2:
        k = _key(case, load)
        a = np.asarray(out["alpha_" + k], dtype=float)
        if a.shape != (90,) or not np.all(np.isfinite(a)):
            res.append(check_bool(f"{k}: an optimum exists (90 finite activations)", False,
                                  detail=f"shape {a.shape}, {int(np.sum(~np.isfinite(a)))} "
                                         "non-finite"))
            continue
        viol, c = bound_check(k, a)
        res.append(c)
        # premise: α* really is an equilibrium (α = 0.5 everywhere would pass the bound check)
        c = equilibrium_check_12_2(ctx, case, load, a)
        res.append(c)
        if viol > CTOL or not c.passed:
            continue                               # the checks below assume a feasible point
        res += optimum_checks(ctx, case, load, a, k)
    return res


#: the twins of the forward-difference Jacobian that measure its round-off (12.5's twin and two
#: more): the step scaled by these factors changes the truncation error by ≤ 2⁻⁹ of itself, the
#: round-off pattern entirely
TWIN_STEPS = (1 + 2.0 ** -10, 1 - 2.0 ** -10, 1 + 2.0 ** -9)


def twin_parts(ctx, case, load_N, alpha) -> list:
    """(Ji, Jd) at α of the twins (:data:`TWIN_STEPS`) of the scenario's forward-difference
    Jacobian: three Jacobians as correct as the port's, with other round-off patterns."""
    rec = thesis_optimum(ctx, case, load_N)
    p = rec["pieces"]
    twins = ctx.memo(("group12", "twins", case, float(load_N)), lambda: [
        jacobian_pieces(rec["model"], p.q, p.b, p.Gp, p.Gd, method="forward", step=p.step * f)
        for f in TWIN_STEPS])
    return [(t.Ji(alpha), t.Jd(alpha)) for t in twins]


def fd_roundoff_rows(ctx, case, load_N, alpha):
    """Row-wise round-off bound of a forward-difference (Ji, Jd) at α, as 12.5's twin: E_k =
    2·max over the twins and the columns j of |J_δ − J_δ'|_kj (2: the port's and a candidate's
    round-off add up; a row's round-off comes from θ̈_k's evaluations, one size for every j).
    Returns (Ei, Ed), (36,) each."""
    Ji, Jd = thesis_optimum(ctx, case, load_N)["problem"].jacobian_parts(alpha)
    tw = twin_parts(ctx, case, load_N, alpha)
    Ei = 2.0 * np.max([np.max(np.abs(a - Ji), axis=1) for a, _ in tw], axis=0)
    Ed = 2.0 * np.max([np.max(np.abs(d - Jd), axis=1) for _, d in tw], axis=0)
    return Ei, Ed


def critical_eig_band(J, E):
    """(max Re λ, band): the critical eigenvalue of J and how far a Jacobian with row-wise
    round-off E (36,) can move it to first order, κ·(Σ_k|w_k|E_k)(Σ_j|v_j|), plus LAPACK's
    κ·64·eps·‖J‖₂ (κ = 1/|wᴴv|, unit left/right vectors)."""
    lam, kappa, vl, vr = _eig_condition(J)
    band = float(kappa[0] * (np.abs(vl[:, 0]) @ E) * np.abs(vr[:, 0]).sum()
                 + kappa[0] * 64 * EPS * np.linalg.norm(J, 2))
    return float(lam.real[0]), band


def critical_eig_spread(ctx, case, load_N, alpha) -> tuple[float, float, float]:
    """(max Re λ, band, first-order bound) of J(α) = Ji + Jd: band = 4 × the spread of max Re λ
    over the three twins (a candidate's own Jacobian is another draw of the same round-off; the
    three twins sample it, 4× covers the draw) + κ·64·eps·‖J‖₂ (LAPACK); the first-order
    componentwise bound κ·(Σ_k|w_k|E_k)(Σ_j|v_j|) (:func:`critical_eig_band`, a worst case over
    sign patterns, far above what round-off does) is returned for the detail."""
    problem = thesis_optimum(ctx, case, load_N)["problem"]
    J = problem.jacobian(alpha)
    Ei, Ed = fd_roundoff_rows(ctx, case, load_N, alpha)
    mre, first = critical_eig_band(J, Ei + Ed)
    band = twin_spread_band(J, [ti + td for ti, td in twin_parts(ctx, case, load_N, alpha)])[1]
    return mre, band, first


def twin_spread_band(J, twins) -> tuple[float, float]:
    """(max Re λ of J, band): 4 × the spread of max Re λ over the ``twins`` (Jacobians as correct
    as J, with other round-off patterns: a candidate's own is another draw; 4× covers the draw)
    + LAPACK's κ·64·eps·‖J‖₂ of the critical eigenvalue (κ = 1/|wᴴv|, unit vectors)."""
    lam, kappa, _, _ = _eig_condition(J)
    mre = float(lam.real[0])
    tw = [float(np.max(np.linalg.eigvals(t).real)) for t in twins]
    band = 4 * max(abs(t - mre) for t in tw) + float(kappa[0] * 64 * EPS * np.linalg.norm(J, 2))
    return mre, band


def stable_check(label, mre, band, first):
    """12.2's "stable" check of an optimum: max Re λ of the reference's J(α) + margin ≤ ctol +
    ``band`` (:func:`critical_eig_spread`; ``first`` is its first-order bound, for the detail)."""
    return check(f"{label}: stable — max Re λ(J(α)) + margin, J recomputed by the reference "
                 "at the candidate's α", mre + MARGIN, CTOL + band,
                 "the constraint Re λ ≤ −margin (1e−6 1/s) met to the constraint tolerance "
                 "1e−6, plus the round-off of another implementation's own Jacobian in its "
                 "constraint: 4 × the spread of max Re λ over three twin Jacobians (steps "
                 "δ·(1 ± 2⁻¹⁰), δ·(1 + 2⁻⁹)) and LAPACK's κ·64·eps·‖J‖₂",
                 detail=f"max Re λ = {mre:.6g} 1/s, band {band:.2g} 1/s (first-order worst "
                        f"case {first:.2g} 1/s)")


def optimum_checks(ctx, case, load_N, a, label) -> list:
    """Is the feasible α an optimum of the scenario (12.2)? Stable — max Re λ of the
    reference's J(α) ≤ −margin + ctol + the first-order move of the critical eigenvalue under
    another implementation's forward-difference round-off (its optimiser saw its own Jacobian);
    optimal — P(α) (written-out sum, reference masses) within the optimiser's tolerance of the
    reference optimum's power (SAME_OPTIMUM_REL = 10× SLSQP's ftol, relative), and first-order
    (KKT) conditions (spine_ref.analysis.optimality.kkt_residual ≤ KKT_REL_TOL of ‖∇P‖∞; at a
    coalescing leading pair those of the ball of radius sampling_radius, the gradients sampled)."""
    rec = thesis_optimum(ctx, case, load_N)
    problem, model = rec["problem"], rec["model"]
    res = []
    res.append(stable_check(label, *critical_eig_spread(ctx, case, load_N, a)))
    m_ref = _ref_masses(model)
    P = _hand_power(a, m_ref)
    r = rec["result"]
    if r.alpha is None:
        res.append(check_bool(f"{label}: the reference optimum exists", False, detail=r.reason))
        return res
    P_ref = _hand_power(r.alpha, m_ref)
    tolP = SAME_OPTIMUM_REL * max(P_ref, 1.0)
    res.append(check(f"{label}: optimal — |P(α) − P(reference optimum)|", abs(P - P_ref), tolP,
                     "the optimiser's tolerance: SAME_OPTIMUM_REL = 1e−5 relative (10× SLSQP's "
                     "ftol 1e−6, ASSUMPTIONS A-8; starts reaching the same optimum differ by "
                     "less); a lower P than the reference's would mean the reference is not "
                     "optimal — reported as a failure too",
                     detail=f"P(α) = {P:.9g} W, reference {P_ref:.9g} W (written-out sum, ρ·PCSA·x0 "
                            "masses)"))
    kkt = kkt_residual(problem, a, MARGIN)
    res.append(check(f"{label}: first-order (KKT) stationarity residual, relative to ‖∇P‖∞",
                     kkt["relative"], KKT_REL_TOL,
                     "KKT_REL_TOL 1e−2: SLSQP's optima of these scenarios reach ≤ 3.3e−4, Octave's "
                     "sqp ≤ 1e−3; a point that is not a KKT point has a residual of order 0.1…1 "
                     "(multipliers by bounded least squares, active set within ACTIVE_TOL 1e−4). "
                     "Where the two leading eigenvalues coalesce (|λ1 − λ2|/2 ≤ 1e−2 1/s, both "
                     "active: normal 0 N) Re λ is not differentiable; the cone then also holds "
                     "their gradients sampled at α ± ρ·u, ρ = 1e−5·P/‖∇P‖₂ (a move the power check "
                     "cannot resolve; Goldstein's ε-subdifferential, gradient sampling), so "
                     "another optimiser's point of the same optimum is judged by the first-order "
                     "conditions of that ball",
                     detail=f"{kkt['n_active_bounds']} active bounds, {kkt['n_active_eigs']} active "
                            f"eigenvalues" + (f"; coalescing pair sampled at ρ = "
                                              f"{kkt['radius']:.2g}" if kkt["n_sampled"] else "")))
    return res


# =============================================================================================
# 12.5 — stability at the optimum
def eigenvalue_tolerances(J, J_twin, absJ, eig=None):
    """Tolerances tol_i (36,) of task 12.5 on the eigenvalues λ_i of J (sorted as
    :func:`_eig_condition`), and their parts: the forward-difference round-off bound fd_i and the
    row bounds E_k (checks_12_5's comment gives the derivation):

        E_k  = 2·max_j |J_twin − J|_kj                     (one size per ROW k: θ̈_k's round-off)
        fd_i = κ_i·(Σ_k |w_ik| E_k)(Σ_j |v_ij|)             (first-order, componentwise; κ_i once)
        tol_i = κ_i·eps·(2‖J‖₂ + 90‖absJ‖₂) + fd_i          (LAPACK's bound + assembly rounding)

    with unit left/right eigenvectors w_i, v_i and κ_i = 1/|w_iᴴ v_i|. ``eig``: (kappa, vl, vr)
    of J when already computed."""
    kappa, vl, vr = _eig_condition(J)[1:] if eig is None else eig
    nJ = float(np.linalg.norm(J, 2))
    E_row = 2.0 * np.max(np.abs(J_twin - J), axis=1)
    fd_i = kappa * (np.abs(vl).T @ E_row) * np.abs(vr).sum(axis=0)
    tol_i = kappa * EPS * (2 * nJ + 90 * float(np.linalg.norm(absJ, 2))) + fd_i
    return tol_i, fd_i, E_row


@task("12.5", reference="eigenvalues recomputed with np.linalg.eigvals from the forward-difference "
      "pieces (Ji + Jd) and from the accurate central4 pieces; θ̈ at x̄ from the nonlinear model and "
      "from the Pinocchio/complex-step reference; third-party engine: the exported .osim (the "
      "muscles' stiffness and damping as ExpressionBasedPathForces) linearised and simulated "
      "forward by OpenSim 4.6", kind="identity/property")
def outputs_12_5(ctx):
    r = thesis_optimum(ctx)["result"]
    ev = np.asarray(r.eigenvalues)
    return {"alpha": np.asarray(r.alpha), "eigenvalues": np.c_[ev.real, ev.imag]}


def reported_eigenvalue_check(ctx, a, cand) -> tuple:
    """12.5's first check: the candidate's eigenvalues ``cand`` (36, 2) against eigvals of the
    port's Ji + Jd at the candidate's α (finite, (90,)), tolerance per eigenvalue as derived
    below. Returns (check, {J, lam2, kappa, vl, vr, nJ, fd_i}) for the checks that follow."""
    m = _thesis(ctx)
    pieces = thesis_optimum(ctx)["pieces"]
    J = pieces.Ji(a) + pieces.Jd(a)
    lam, kappa, vl, vr = _eig_condition(J)
    lam2 = _sorted_eigs(J)
    nJ = float(np.linalg.norm(J, 2))
    # LAPACK's eigenvalue error bound is eps·‖J‖/rcond = κ_i·eps·‖J‖ (LAPACK Users' Guide §4.8);
    # the candidate's J (Jc + α@Ja_flat) and Ji + Jd differ by assembly rounding ≲ 90 eps
    # relative of |J0| + Σα|Ja| (90 products summed).
    absJ = (np.abs(pieces.J0) + np.abs(pieces.Jd0)
            + np.tensordot(np.abs(a), np.abs(pieces.Ja) + np.abs(pieces.Jda), axes=1))
    # Another implementation forms its own forward-difference Jacobian: its θ̈ evaluations round
    # differently, and a forward difference of step δ turns that into ≈ eps·|terms|/δ (≈ 1e−9
    # relative) in J — far above LAPACK's bound. The round-off level of THIS Jacobian is measured
    # by a twin with the step scaled by 1 + 2⁻¹⁰: the truncation error changes by only 2⁻¹⁰ of
    # itself, the round-off pattern entirely. Row k of J is (θ̈_k(x + δe_j) − θ̈_k(x))/δ, whose
    # round-off comes from θ̈_k's evaluations and so has one size for every column j: the bound
    # E_k = 2·max_j |J_δ − J_δ'|_kj (2: the port's and a candidate's round-off, each ≈ the twin's
    # difference / √2, add up to ≤ √2 of it, rounded up). First-order componentwise perturbation:
    # |Δλ_i| ≤ (Σ_k |w_ik| E_k)(Σ_j |v_ij|) / |w_iᴴ v_i|.
    twin = ctx.memo(("group12", "forward_roundoff_twin"),
                    lambda: jacobian_pieces(m, pieces.q, pieces.b, pieces.Gp, pieces.Gd,
                                            method="forward", step=pieces.step * (1 + 2.0 ** -10)))
    tol_i, fd_i, E_row = eigenvalue_tolerances(J, twin.Ji(a) + twin.Jd(a), absJ,
                                               (kappa, vl, vr))
    cz = cand[:, 0] + 1j * cand[:, 1] if cand.shape == (36, 2) else np.full(36, np.nan)
    ratio = float(np.max(np.abs(cz - lam2) / tol_i)) if np.all(np.isfinite(cz)) else np.inf
    c = check("reported eigenvalues vs np.linalg.eigvals(Ji + Jd), |Δλ_i| / tol_i", ratio,
              1.0, "tol_i = κ_i·eps·(2‖J‖₂ + 90‖|J0|+Σα|Ja|‖₂) + the forward-difference "
              "round-off of another implementation's own Jacobian, (Σ_k|w_ik|E_k)(Σ_j|v_ij|)"
              "/|w_iᴴv_i| with E_k = 2·max_j|J_δ − J_δ'|_kj (a twin of step δ·(1 + 2⁻¹⁰)): "
              "LAPACK's bound per eig call, the assembly rounding, the round-off of FD",
              detail=f"‖J‖₂ = {nJ:.3g}, max_k E_k = {E_row.max():.2g}, κ(critical) = "
                     f"{kappa[0]:.3g}, tol(critical) = {tol_i[0]:.2g} 1/s")
    return c, {"J": J, "lam2": lam2, "kappa": kappa, "vl": vl, "vr": vr, "nJ": nJ,
               "fd_i": fd_i}


def stability_constraint_checks(mre: float, kappa_crit: float, nJ: float) -> list:
    """12.5's two stability checks on the largest real part ``mre`` of λ(Ji + Jd) (1/s), the
    critical eigenvalue's condition number ``kappa_crit`` and ‖J‖₂ ``nJ``:

    * the optimiser's constraint Re λ ≤ −margin met to the constraint tolerance:
      mre + MARGIN ≤ CTOL (both 1e−6, fmincon's ConstraintTolerance; Scenario().margin);
    * negative real parts beyond round-off: mre + κ·eps·‖J‖₂ ≤ 0 (LAPACK's error bound of the
      critical eigenvalue, LAPACK Users' Guide §4.8: an upper bound on the true Re λ ≤ 0)."""
    eig_err = float(kappa_crit * EPS * nJ)
    return [check("max Re λ(Ji + Jd) + margin (the optimiser's constraint)", mre + MARGIN, CTOL,
                  "constraint Re λ ≤ −margin (1e-6 1/s) met to the constraint tolerance 1e-6",
                  detail=f"max Re λ = {mre:.6g} 1/s"),
            check("max Re λ(Ji + Jd) < 0 beyond round-off: max Re λ + κ·eps·‖J‖₂",
                  mre + eig_err, 0.0, "negative real parts (docs/model.md §8), with LAPACK's error "
                  "bound κ·eps·‖J‖₂ of the critical eigenvalue added (upper bound ≤ 0)",
                  detail=f"max Re λ = {mre:.6g}, bound {eig_err:.2g}")]


def central4_stability_check(mre_c4: float, mre_c4_h: float, kappa_crit: float, nJ: float,
                             fd_shift: float = float("nan")):
    """12.5's stability check on the accurate Jacobian (central4, h = 5e−4): its largest real
    part ``mre_c4`` plus its own error — the change |Δ(h, h/2)| from the h = 1e−3 value
    ``mre_c4_h`` (O(h⁴): the h/2 value's error is ≈ 1/15 of that change) and LAPACK's
    κ·eps·‖J‖₂ — must be ≤ 0 (an upper bound on the true Re λ). ``fd_shift``: the first-order
    move of the critical eigenvalue from the forward-difference matrix to this one (detail)."""
    unc = abs(mre_c4 - mre_c4_h) + float(kappa_crit * EPS * nJ)
    return check("max Re λ(central4 J) < 0 beyond its own error: max Re λ + |Δ(h, h/2)| + "
                 "κ·eps·‖J‖₂", mre_c4 + unc, 0.0,
                 "negative real parts of the accurate Jacobian (O(h⁴) Richardson, h = 5e-4); "
                 "its error estimated by the change from h = 1e-3 (upper bound ≤ 0)",
                 detail=f"max Re λ(central4) = {mre_c4:.6g} 1/s (h = 1e-3: {mre_c4_h:.6g}); "
                        f"forward-difference error moves the critical eigenvalue by "
                        f"{fd_shift:.3g} 1/s (first order wᴴΔJv/wᴴv) — below the margin "
                        f"{MARGIN:g}, so stability is not a finite-difference artefact")


def equilibrium_checks_12_5(ctx, a) -> list:
    """12.5's equilibrium checks at α (90,): θ̈(x̄, α) of the nonlinear model (state_derivative)
    and from the Pinocchio/complex-step reference (12.1's Aeq, beq), each as max_i |θ̈_i| / s_i
    with s_i = max_j |Aeq_ij| (rad/s² per unit activation), against the optimiser's row-scaled
    tolerance CTOL plus the round-off of the side's matrices (reasons in the checks). Returns
    [the port's check, the reference's check]; the reference's verdict gates the OpenSim runs."""
    m = _thesis(ctx)
    c = constraints(m, Q_GAIN, B_GAIN)
    s = np.max(np.abs(c.Aeq), axis=1)                     # rad/s² per unit activation, per DOF
    qdd = state_derivative(m, np.zeros(36), a, Q_GAIN, B_GAIN)[18:]
    rnd = 1e3 * EPS * (90 * float(np.max(np.abs(c.Aeq))) + float(np.max(np.abs(c.beq))))
    port = check("θ̈(x̄, α*) of the nonlinear model (state_derivative), max_i |θ̈_i| / s_i",
            float(np.max(np.abs(qdd) / s)), CTOL + rnd / float(s.min()),
            "the optimiser's tolerance 1e-6 on the row-scaled residual means "
            "|θ̈_i| ≤ 1e-6·s_i rad/s², s_i = max_j |Aeq_ij|; plus the 12.3 round-off "
            "1e3·eps·(90·max|Aeq| + max|beq|) / min s_i",
            detail=f"s_i = {s.min():.3g}…{s.max():.3g} rad/s² per unit activation, so "
                   f"|θ̈_i| ≤ {CTOL * s.min():.2g}…{CTOL * s.max():.2g} rad/s²; "
                   f"max |θ̈| = {float(np.max(np.abs(qdd))):.3g} rad/s²")
    Aeq_ref, beq_ref, cond, _ = _reference_12(ctx)
    qdd_ref = Aeq_ref @ a - beq_ref
    rnd_ref = 16 * cond * EPS * (float(np.max(np.abs(Aeq_ref))) * float(np.sum(a))
                                 + float(np.max(np.abs(beq_ref))))
    s_ref = np.max(np.abs(Aeq_ref), axis=1)
    ref = check("θ̈(x̄, α*) from Pinocchio Mm, Gm and complex-step moment arms, "
             "max_i |θ̈_i| / s_i", float(np.max(np.abs(qdd_ref) / s_ref)),
             CTOL + rnd_ref / float(s_ref.min()),
             "1e-6 row-scaled equilibrium tolerance plus the 12.1 reference error "
             "16·cond(Mm)·eps·(max|Aeq|·Σα + max|beq|) / min s_i",
             detail=f"max |θ̈| = {float(np.max(np.abs(qdd_ref))):.3g} rad/s², "
                    f"cond(Mm) = {cond:.3g}")
    return [port, ref]


def opensim_gate(a, eq_ok: bool, mre: float, fd_crit: float) -> tuple[bool, float]:
    """(run, bound violation): whether 12.5 runs OpenSim at α (90,) — a feasible, stable point:
    the bound violation max(−min α, max α − 1, 0) ≤ CTOL (12.2's acceptance tolerance), the
    reference equilibrium met (``eq_ok``), and the constraint mre + MARGIN ≤ CTOL + fd_crit, the
    last term the forward-difference round-off bound of the critical eigenvalue (another
    implementation's own Jacobian may sit there). OpenSim integrating a model built from a
    garbage α is a native call that may not return (issue 25)."""
    a = np.asarray(a, dtype=float)
    viol = float(max(0.0, -a.min(), a.max() - 1.0))
    return bool(viol <= CTOL and eq_ok and mre + MARGIN <= CTOL + fd_crit), viol


@outputs_12_5.checks
def checks_12_5(ctx, out):
    m = _thesis(ctx)
    a = np.asarray(out["alpha"], dtype=float)
    cand = np.asarray(out["eigenvalues"], dtype=float)
    res = []
    if a.shape != (m.n_muscles,) or not np.all(np.isfinite(a)):
        return [check_bool("α: 90 finite activations", False,
                           detail=f"shape {a.shape}, {int(np.sum(~np.isfinite(a)))} non-finite")]
    # (1) independent eigenvalues of the matrix the optimiser used: Ji + Jd from the pieces
    c_eig, e = reported_eigenvalue_check(ctx, a, cand)
    res.append(c_eig)
    J, lam2, kappa, vl, vr, nJ, fd_i = (e[k] for k in ("J", "lam2", "kappa", "vl", "vr",
                                                     "nJ", "fd_i"))
    mre = float(lam2.real.max())
    res += stability_constraint_checks(mre, float(kappa[0]), nJ)
    # (2) accurate Jacobian (Richardson central differences): not the matrix the optimiser saw
    c4 = ctx.memo(("group12", "central4_reflex"),
                  lambda: (jacobian_pieces(m, Q_GAIN, B_GAIN, 10.0, 0.0, method="central4"),
                           jacobian_pieces(m, Q_GAIN, B_GAIN, 10.0, 0.0, method="central4",
                                           step=0.5 * 1e-3)))
    Jc4, Jc4h = c4[0].J(a), c4[1].J(a)
    lam_c4, kap_c4 = _eig_condition(Jc4h)[:2]
    mre_c4 = float(lam_c4.real[0])
    mre_c4_h = float(_sorted_eigs(Jc4).real.max())
    w, v = vl[:, 0], vr[:, 0]
    shift = complex((w.conj() @ (Jc4h - J) @ v) / (w.conj() @ v))
    res.append(central4_stability_check(mre_c4, mre_c4_h, float(kap_c4[0]),
                                        float(np.linalg.norm(Jc4h, 2)), shift.real))
    # (3) equilibrium: the nonlinear model's acceleration at x̄ is ~0
    eq = equilibrium_checks_12_5(ctx, a)
    res += eq
    # (4) third-party engine (issue 21): OpenSim's own linearisation of the exported model with
    # the muscles' stiffness and damping, and its forward simulation from a small perturbation —
    # only at a feasible, stable α (OpenSim integrating a model built from a garbage α is a
    # native call that may not return: issue 25)
    eq_ok = eq[1].passed
    run, viol = opensim_gate(a, eq_ok, mre, float(fd_i[0]))
    if not run:
        res.append(check_bool("OpenSim linearisation and forward simulation of the exported model "
                              "at α", False,
                              detail=f"not run: α is not a feasible stable point (bound violation "
                                     f"{viol:.3g}, equilibrium {'met' if eq_ok else 'not met'}, "
                                     f"max Re λ = {mre:.4g} 1/s)"))
        return res
    Ji_c4, Ji_c4h = c4[0].Ji(a), c4[1].Ji(a)
    runs = ctx.memo(("group12", "opensim_stability", a.tobytes()),
                    lambda: opensim_stability.stability_runs(m, thesis_optimum(ctx)["scenario"], a))
    res += opensim_stability.opensim_checks_12_5(
        m.params, runs, {"reflex": Jc4h, "intrinsic": Ji_c4h},
        {"reflex": np.abs(Jc4h - Jc4), "intrinsic": np.abs(Ji_c4h - Ji_c4)})
    return res


# =============================================================================================
# 12.6 — metabolic power at the optimum; a second formulation reaches the same optimum
def _ref_masses(model):
    """ρ·PCSA·x0 per muscle, in the model's muscle order: ρ typed from docs/model.md §8/A-13.2, PCSA read
    from the text transcription (spine_ref/data/muscle_paths.csv, csv module), x0 the length at
    θ = 0 from the independent legacy kinematics along the text paths (references.spec_constants)."""
    return (MUSCLE_DENSITY_REF * spec_constants.pcsa_cm2(model.names) * 1e-4
            * spec_constants.rest_lengths(model.params, model.names))


def _hand_power(alpha, masses) -> float:
    """P = Σ m·(74·0.5·sin(απ/2) + 111·0.5·(1 − cos(απ/2))) written out with math (docs/model.md §8)."""
    import math
    terms = [float(mk) * (74.0 * 0.5 * math.sin(float(ak) * math.pi / 2)
                          + 111.0 * 0.5 * (1.0 - math.cos(float(ak) * math.pi / 2)))
             for ak, mk in zip(alpha, masses)]
    return math.fsum(terms)


@task("12.6", reference="written-out sum with math.sin/math.cos over the 90 muscles, masses "
      "ρ·PCSA·x0 from the text PCSA and legacy kinematics; hand case of hand_costfun; the same "
      "optimum from a second stability formulation (spectral abscissa)", kind="hand calculation")
def outputs_12_6(ctx):
    opt = thesis_optimum(ctx)
    r, prob = opt["result"], opt["problem"]
    return {"P_hand_case": np.array(costfun(HAND_ALPHA, HAND_MASSES)[0]),
            "masses": np.asarray(prob.masses), "alpha_opt": np.asarray(r.alpha),
            "P_opt": np.array(costfun(r.alpha, prob.masses)[0]),
            "P_reported": np.array(r.power)}


def _kkt_multipliers(problem, alpha):
    """Least-squares Lagrange multipliers at α of: row-scaled equilibrium (ν) and the critical
    eigenvalue (μ), from stationarity on the free activations (0 < α < 1):
    ∇P + Asᵀν + μ∇Re λ₁ = 0. Returns ν, μ, the stationarity residual, As, scale s."""
    J = problem.jacobian(alpha)
    _, _, vl, vr = _eig_condition(J)
    w, v = vl[:, 0], vr[:, 0]
    g_lam = np.real(np.einsum("a,mab,b->m", w.conj(), problem.Ja_total, v) / (w.conj() @ v))
    _, gP = costfun(alpha, problem.masses)
    s = np.max(np.abs(problem.Aeq), axis=1)
    As = problem.Aeq / s[:, None]
    free = (alpha > 0) & (alpha < 1)
    M = np.c_[As[:, free].T, g_lam[free]]
    x = np.linalg.lstsq(M, -gP[free], rcond=None)[0]
    return x[:-1], float(x[-1]), float(np.max(np.abs(M @ x + gP[free]))), As, s, free


def power_sum_tolerance(masses, P_ref) -> float:
    """Tolerance of 12.6's P(α*) of costfun against the written-out sum (``_hand_power``):
    8·eps·P(1) (each of the 90 terms ≤ 4 roundings of a value ≤ its term at α = 1, and two ways
    of writing 1 − cos; P(1) = 92.5·Σm bounds Σ|terms|) + (90 + 40)·eps·P (the 90-term summation
    and the masses' ≲ 40 eps relative error)."""
    P1 = 92.5 * float(np.sum(masses))            # P(α = 1), bound of Σ|terms|
    return 8 * EPS * P1 + (90 + 40) * EPS * float(P_ref)


def power_sum_check(P_opt, alpha, masses):
    """12.6's P(α*) of costfun against the written-out sum at the same α and the reference
    masses, to :func:`power_sum_tolerance`."""
    P_ref = _hand_power(alpha, masses)
    return compare("P(α*) of costfun vs the written-out sum (math.sin/cos, fsum)",
                   P_opt, P_ref, power_sum_tolerance(masses, P_ref),
                   "8·eps·P(1) (≤ 4 roundings per term, two ways of writing 1 − cos) + "
                   "(90 + 40)·eps·P (90-term summation, mass relative error)",
                   detail=f"P = {P_ref:.15g} W")


def first_order_gap_bound(problem, a, b) -> tuple[float, dict]:
    """Tolerance of 12.6's |P(a) − P(b)| for a a KKT point (the candidate's optimum) and b the
    optimum of the second formulation: 2× the first-order estimate at a,

        P(b) − P(a) ≈ ∇P·Δα = −νᵀAₛΔα − μ∇λ₁·Δα + (stationarity residual)·Δα + ½Δαᵀ∇²PΔα,

    bounded by |ν|·(|r_a| + |r_b|) + |μ|·|λ₁(b) − λ₁(a)| + ‖res‖·‖Δα_free‖₁ + ½·max ∂²P·‖Δα‖²
    (AₛΔα = r_b − r_a, the row-scaled equilibrium residuals; ∇λ₁·Δα ≈ λ₁(b) − λ₁(a); ∂²P/∂α² ≤
    m·(π/2)²·55.5). The multipliers (ν, μ) by least squares on a's free activations
    (``_kkt_multipliers``). Returns (tol, the parts and multipliers)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    nu, mu, kkt_res, As, s, free = _kkt_multipliers(problem, a)
    ra = As @ a - problem.beq / s
    rbv = As @ b - problem.beq / s
    da = b - a
    lam_a = float(_sorted_eigs(problem.jacobian(a)).real[0])
    lam_b = float(_sorted_eigs(problem.jacobian(b)).real[0])
    curv = float(np.max(problem.masses)) * (np.pi / 2) ** 2 * 55.5
    parts = {"equilibrium": float(np.abs(nu) @ (np.abs(ra) + np.abs(rbv))),
             "stability": abs(mu) * abs(lam_b - lam_a),
             "stationarity": kkt_res * float(np.sum(np.abs(da[free]))),
             "curvature": 0.5 * curv * float(da @ da)}
    tol = 2 * (parts["equilibrium"] + parts["stability"] + parts["stationarity"]
               + parts["curvature"])
    return tol, {**parts, "nu": nu, "mu": mu, "da_max": float(np.max(np.abs(da)))}


def comparable_point(problem, a) -> bool:
    """12.6's gate before the first-order comparison: α* of the right shape, finite, within its
    bounds to CTOL, in equilibrium to 10·CTOL (row-scaled residual; the optimiser accepts ≤
    CTOL, 10× leaves room for the reference's rounding) and with free activations (the
    multipliers are fitted on them)."""
    a = np.asarray(a, dtype=float)
    if a.shape != (problem.n_muscles,) or not bool(np.all(np.isfinite(a))):
        return False
    sc = np.max(np.abs(problem.Aeq), axis=1)
    return (float(max(0.0, -a.min(), a.max() - 1.0)) <= CTOL
            and float(np.max(np.abs(problem.Aeq @ a - problem.beq) / sc)) <= 10 * CTOL
            and bool(np.any((a > 0) & (a < 1))))


def second_formulation_check(problem, a, P_opt, b, P_b):
    """12.6's check that the candidate's optimum a (power P_opt) is the optimum b (power P_b) of
    the second stability formulation: |P_opt − P_b| ≤ :func:`first_order_gap_bound`, after
    :func:`comparable_point`."""
    name = "P(α*) vs the optimum of the spectral-abscissa formulation (same starts)"
    if not comparable_point(problem, a):
        return check_bool(name, False, detail="not compared: α_opt is not a feasible point with "
                          "free activations (bounds, equilibrium)")
    tol2, p = first_order_gap_bound(problem, a, b)
    return check(name, abs(float(P_opt) - float(P_b)), tol2,
                 "2× the first-order KKT estimate |ν|·(|r_a| + |r_b|) + |μ|·|Δλ₁| + "
                 "‖stationarity residual‖·‖Δα‖₁ + ½·max ∂²P·‖Δα‖² (multipliers by least "
                 "squares on the free activations; r = row-scaled equilibrium residuals)",
                 detail=f"P_abscissa = {float(P_b):.12g} W; μ = {p['mu']:.3g} W·s, Σ|ν| = "
                        f"{float(np.sum(np.abs(p['nu']))):.3g} W; ‖Δα‖∞ = "
                        f"{p['da_max']:.2g}; trust-constr is not used: it stops "
                        f"≈ 1 W above this optimum on the trunk problem (docs/optimisation.md)")


def hand_and_mass_checks_12_6(P_hand, masses, m_ref) -> list:
    """12.6's hand-case power and muscle masses: P of the 3-muscle hand case (hand_costfun.py)
    to 8 ulp of HAND_POWER, and the masses (90,) against the reference ρ·PCSA·x0 ``m_ref`` to
    40 eps relative (reasons in the checks)."""
    # x0: ≤ 7 segments, each a rotation (3 products, 2 sums per coordinate), an origin chain
    # of ≤ 6 sums, a norm: ≲ 32 eps relative; ρ·PCSA·1e-4·x0: 3 more roundings
    return [compare("P of the 3-muscle hand case (hand_costfun.py)", P_hand,
                    HAND_POWER, 8 * EPS * HAND_POWER,
                    "8 ulp of P: three terms of ≤ 4 roundings each (1/3 not exact: "
                    "≈ 5e-15 W, see hand_costfun.py)"),
            compare("muscle masses vs ρ·PCSA·x0 (text PCSA, legacy kinematics)",
                    masses, m_ref, 40 * EPS, "relative: ≲ 32 eps for x0 from two "
                    "kinematics codes plus 3 product roundings", rel=True,
                    detail=f"Σ masses = {float(np.sum(m_ref)):.6g} kg")]


@outputs_12_6.checks
def checks_12_6(ctx, out):
    opt = thesis_optimum(ctx)
    model, problem = opt["model"], opt["problem"]
    m_ref = _ref_masses(model)
    res = hand_and_mass_checks_12_6(out["P_hand_case"], out["masses"], m_ref)
    a = np.asarray(out["alpha_opt"], dtype=float)
    res.append(power_sum_check(out["P_opt"], a, m_ref))
    res.append(compare("reported power of the optimum = costfun(α*)", out["P_reported"],
                       out["P_opt"], 0.0, "the same expression at the same α: exact"))
    # second formulation: spectral abscissa (one constraint, max Re λ + margin ≤ 0), same starts
    rb = ctx.memo(("group12", "abscissa_optimum"),
                  lambda: optimize(problem, formulation="abscissa",
                                   start_points=opt["result"].start_points))
    if not rb.success:
        res.append(check_bool("abscissa formulation finds an optimum", False, detail=rb.reason))
        return res
    res.append(second_formulation_check(problem, a, out["P_opt"], rb.alpha, rb.power))
    return res
