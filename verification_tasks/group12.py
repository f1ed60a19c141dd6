"""Group 12 — optimisation procedure (SPEC §8; optimize.m, spineaccA.m, spineaccP.m).

Tasks 12.1, 12.3, 12.4 (this block): constraints, the affine split of the accelerations, the
finite-difference Jacobians. The thesis model (normal lordosis, 200 N) with q = 20, b = 2
(SPEC §11) at the reference state x̄ = 0. Tasks 12.2, 12.5, 12.6 are added below by their owner.
"""
from __future__ import annotations

import numpy as np

from legacy_fixtures import pinocchio_chain as pc
from spine_ref.jacobians import LEGACY_STEP, jacobian_pieces
from spine_ref.spineacc import affine_split, constraints, rest_lengths, state_derivative

from .group11 import _paths
from .registry import check, check_bool, compare, task

EPS = np.finfo(float).eps
Q_GAIN, B_GAIN = 20.0, 2.0          # SPEC §11
SEED_12 = 1212


def _thesis(ctx):
    return ctx.thesis_model("normal_58.1", 200.0)


# =============================================================================================
# 12.1 — Aeq, beq, A, B
def _cs_dML(model):
    """∂ML/∂θ (90, 18) at θ = 0 by complex step of the independent legacy chain."""
    from legacy_fixtures import legacy_kinematics as lk
    p = model.params
    lam, L, Lp = p.lordosis_rad, p.spacings, p.Lp
    paths = _paths(model.M)
    th = np.zeros(18)
    return np.array([[lk.partial(lambda t: lk.muscle_length(t, lam, L, Lp, path), th, i)
                      for i in range(18)] for path in paths])


def _cs_load_Q(model):
    from legacy_fixtures import legacy_kinematics as lk
    p = model.params
    lam, L, Lp = p.lordosis_rad, p.spacings, p.Lp
    th = np.zeros(18)
    Q = np.zeros(18)
    for row, mag in zip(model.E, model.load_magnitudes_N):
        po, bo, pt, bt = row[1:4], int(row[4]), row[5:8], int(row[8])
        d = lk.point_position(th, lam, L, Lp, pt, bt) - lk.point_position(th, lam, L, Lp, po, bo)
        F = mag * d / np.linalg.norm(d)
        Q += np.array([F @ lk.partial(lambda t: lk.point_position(t, lam, L, Lp, po, bo), th, i)
                       for i in range(18)])
    return Q


def _reference_12(ctx):
    """Independent Aeq, beq at x̄: Pinocchio Mm and Gm, complex-step moment arms and load work.
    At x̄ the disc angles and rates are exactly zero (no disc moment) and θ̇ = 0 (no Coriolis);
    the muscle tension per unit activation is fmax (ML = x0, MV = 0)."""
    def build():
        m = _thesis(ctx)
        Mm = pc.mass_matrix(np.zeros(18), m.params)
        G = pc.gravity(np.zeros(18), m.params)
        dML = _cs_dML(m)
        Aeq = np.linalg.solve(Mm, -(dML * m.fmax_N[:, None]).T)
        beq = -np.linalg.solve(Mm, _cs_load_Q(m) - G)
        return Aeq, beq, np.linalg.cond(Mm)
    return ctx.memo(("group12", "reference"), build)


def _equilibrium_alpha(Aeq, beq):
    """A feasible α ∈ [0, 1]^90 with Aeq·α = beq: bounded least squares (scipy lsq_linear; the
    optimiser proper is spine_ref.optimize). Returns α and the residual norm."""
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
    Aeq_ref, beq_ref, cond = _reference_12(ctx)
    # solve of an 18×18 system with cond(Mm): relative error ≲ cond·eps; 16× margin for the
    # different factorisations and right-hand sides rounded at ≈ 1e−16 relative
    tolA = 16 * cond * EPS * float(np.max(np.abs(Aeq_ref)))
    tolb = 16 * cond * EPS * float(np.max(np.abs(beq_ref)))
    Aeq, beq = np.asarray(out["Aeq"]), np.asarray(out["beq"])
    alpha, resid = _equilibrium_alpha(Aeq, beq)
    qdd = state_derivative(m, np.zeros(36), alpha, Q_GAIN, B_GAIN)[18:]
    scale = float(np.max(np.abs(Aeq)) * np.sum(alpha) + np.max(np.abs(beq)))
    return [
        compare("Aeq vs Pinocchio/complex-step reference", Aeq, Aeq_ref, tolA,
                f"16·cond(Mm)·eps·max|Aeq|, cond(Mm) = {cond:.3g}"),
        compare("beq vs Pinocchio/complex-step reference", beq, beq_ref, tolb,
                f"16·cond(Mm)·eps·max|beq|, cond(Mm) = {cond:.3g}"),
        check("θ̈ = 0 at x̄ for the equilibrium α (direct state_derivative)",
              float(np.max(np.abs(qdd))), resid + 1e3 * EPS * scale,
              "least-squares residual |Aeq·α − beq| plus 1e3·eps·(max|Aeq|·Σα + max|beq|) "
              "(cancellation of ≈ 90 muscle terms)",
              detail=f"equilibrium residual {resid:.3g} rad/s², Σα = {np.sum(alpha):.4g}"),
        check_bool("A = −I", bool(np.array_equal(out["A"], -np.eye(m.n_muscles)))),
        check_bool("B = 0", bool(np.array_equal(out["B"], np.zeros(m.n_muscles)))),
    ]


# =============================================================================================
# 12.3 — qddP, qddA
def _states_12_3(ctx):
    rng = np.random.default_rng(SEED_12)
    return np.vstack([np.zeros(36), ctx.stateo, rng.uniform(-0.3, 0.3, (3, 36))])


@task("12.3", reference="direct nonlinear evaluation of θ̈(α) (state_derivative) at random α and "
      "states", kind="identity/property")
def outputs_12_3(ctx):
    sp = affine_split(_thesis(ctx), _states_12_3(ctx), Q_GAIN, B_GAIN)
    return {"qddP": sp.qddP, "qddA": sp.qddA}


@outputs_12_3.checks
def checks_12_3(ctx, out):
    m = _thesis(ctx)
    X = _states_12_3(ctx)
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
    m = _thesis(ctx)
    ref = ctx.memo(("group12", "central4"),
                   lambda: jacobian_pieces(m, Q_GAIN, B_GAIN, method="central4"))
    ref2 = jacobian_pieces(m, Q_GAIN, B_GAIN, method="central4", step=ref.step / 2)
    Jp, Ja = np.asarray(out["Jp"]), np.asarray(out["Ja"])
    # analytic damping block of Ja at x̄: ∂θ̈/∂θ̇ = −Mm⁻¹ fmax (b/x0) g gᵀ, g = ∂ML/∂θ
    Mm = pc.mass_matrix(np.zeros(18), m.params)
    g = ref.dMLdq
    x0 = rest_lengths(m)
    damp = -np.linalg.solve(Mm[None], (m.fmax_N * B_GAIN / x0)[:, None, None]
                            * g[:, :, None] * g[:, None, :])
    errs, steps = [], []
    for f in FD_FACTORS:
        j = jacobian_pieces(m, Q_GAIN, B_GAIN, method="forward", step=LEGACY_STEP * f)
        errs.append(max(np.max(np.abs(j.J0 - ref.J0)), np.max(np.abs(j.Ja - ref.Ja))))
        steps.append(LEGACY_STEP * f)
    slope = float(np.polyfit(np.log(steps), np.log(errs), 1)[0])
    err_legacy = max(float(np.max(np.abs(Jp - ref.J0))), float(np.max(np.abs(Ja - ref.Ja))))
    # forward-difference error model: truncation δ·|f''|/2 (linear in δ, fitted from the larger
    # steps: errs[0]·δ/δ0) + round-off ≈ eps·|f|/δ (|f| = max|qddA|·1, per unit activation)
    fmag = float(max(np.max(np.abs(ref.qddA)), np.max(np.abs(ref.qddP))))
    predicted = errs[0] * LEGACY_STEP / steps[0] + 8 * EPS * fmag / LEGACY_STEP
    ref_err = max(float(np.max(np.abs(ref2.J0 - ref.J0))), float(np.max(np.abs(ref2.Ja - ref.Ja))))
    return [
        check("forward (1e−5°) vs central4 reference, Jp and Ja", err_legacy, 2 * predicted,
              "2× the forward-difference error model δ|f''|/2 + 8·eps|f|/δ (|f''| fitted at 1e−4°)",
              detail=f"max|J| = {float(np.max(np.abs(ref.Ja))):.3g}; errors at steps "
              + ", ".join(f"{np.rad2deg(s):.0e}°: {e:.3g}" for s, e in zip(steps, errs))),
        check("log–log slope of the forward-difference error vs step (1e−4°…1e−2°)",
              abs(slope - 1.0), 0.1, "forward differences are first order: slope 1 ± 0.1",
              detail=f"slope {slope:.4f}"),
        check("central4 reference self-consistency (h vs h/2)", ref_err, 1e-2 * err_legacy,
              "the reference must be ≥ 100× more accurate than the legacy forward difference"),
        compare("central4 Ja damping block vs analytic −Mm⁻¹ fmax (b/x0) g gᵀ",
                ref.Ja[:, 18:, 18:], damp, 1e-9 * float(np.max(np.abs(damp))),
                "Richardson O(h⁴) ≈ 1e−12 relative plus cond(Mm)·eps ≈ 1e−11 relative; 1e−9 "
                "relative leaves margin"),
    ]
