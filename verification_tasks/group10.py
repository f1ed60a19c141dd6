"""Group 10 — intervertebral disc moments (tasks 10.1, 10.2; IVD_calcs.mlx, docs/model.md §6).

10.1 reference: an independent quaternion swing–twist decomposition (references/swing_twist.py:
scipy rotations for the bodies, quaternion projection for the twist) at the verification inputs
and at seeded random postures; the small-angle limit (planar and twist angle vectors → the
relative rotation vector, within the second-order BCH term); zero moment at the reference posture
for every lordosis case; dφ/dt = ω_r·n against a central difference of the reference angle.
Franklin's compiled intervertc is not available, so the thesis's legacy comparison cannot be
re-run; the thesis traced its failure to his dummy plane being left misaligned, which is the
condition task 10.2 now checks on every call.

10.2 reference: the residual misalignment after the two rotations at the verification inputs is
round-off; the plane rebuilt independently from the returned angles (scipy rotation vectors)
lands on the body; and inputs built to break it — a deliberately wrong decomposition passed
through ``ivd_calcs(decompose=…)`` and a corrupted (non-rotation) body frame — are detected and
raise SpineRefNumericalError naming the disc.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from spine_ref.base.errors import SpineRefNumericalError
from spine_ref.physics.ivd_calcs import PlanarTwist, ivd_calcs, planar_twist
from spine_ref.frames.kinematics import kinematics
from spine_ref.model.model_parameters import lordosis_case, lordosis_cases

from .references import swing_twist as st
from .registry import check, check_bool, compare, task

EPS = np.finfo(float).eps
SEED = 1010
N_RANDOM = 64
# Angles: both routes are O(10) flops from rotation entries carrying ≲ 10 eps; atan2/rotvec of
# well-conditioned arguments (angles ≤ ~2 rad) add a few ulp → 64 eps ≈ 1.4e-14 rad
# (measured ≤ 5 eps over 300 random postures).
TOL_ANGLE = 64 * EPS
TOL_MOMENT_REL = 64 * EPS   # moments = K·angle + B·rate sums of 4 terms: same budget, relative
SMALL_EPS = (1e-3, 1e-4, 1e-5)
H_FD = 1e-5                 # central difference step for dφ/dt, s


def random_states(n=N_RANDOM, seed=SEED):
    """Seeded postures |θ| ≤ 0.8 rad (q2 far from the gimbal singularity), rates |θ̇| ≤ 1 rad/s."""
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(-0.8, 0.8, (n, 18)), rng.uniform(-1, 1, (n, 18))], axis=1)


def small_states(seed=SEED + 1):
    """θ = ε·u, u ~ U(−1, 1)^18 (fixed), θ̇ = 0, for each ε in SMALL_EPS; shape (3, 36)."""
    u = np.random.default_rng(seed).uniform(-1, 1, 18)
    return np.array([np.concatenate([e * u, np.zeros(18)]) for e in SMALL_EPS])


def pango_state(ctx):
    return np.concatenate([ctx.pango, np.zeros(18)])


@task("10.1", reference="independent quaternion swing–twist decomposition (scipy) at Stateo, "
      "Pango and seeded random postures; small-angle limit; zero moment at the reference posture "
      "of every lordosis case; dφ/dt by central differences",
      kind="independent implementation", legacy_failure="unavailable",
      legacy_note="Franklin's compiled intervertc is unavailable, so the thesis's comparison "
      "against it cannot be re-run; the thesis's failure was his dummy plane left misaligned "
      "after the two rotations (the condition task 10.2 now checks on every call). Checked "
      "instead against an independent quaternion swing–twist decomposition.")
def outputs_10_1(ctx):
    p = ctx.params
    out = {}
    for key, x in (("stateo", ctx.stateo), ("pango", pango_state(ctx)),
                   ("random", random_states()), ("small", small_states())):
        r = ivd_calcs(p, kinematics(p, x))
        out[f"{key}_planar_vector"] = r.planar_vector
        out[f"{key}_twist"] = r.twist
        out[f"{key}_moments"] = r.moments
    r = ivd_calcs(p, kinematics(p, ctx.stateo))
    out["stateo_planar_angle_rate"] = r.planar_angle_rate
    out["stateo_planar_angle"] = r.planar_angle
    out["reference_posture_moments"] = np.stack([
        ivd_calcs(lordosis_case(c), kinematics(lordosis_case(c), np.zeros(36))).moments
        for c in lordosis_cases()])
    return out


def small_angle_check(p, theta, planar_vector, twist, e):
    """10.1's small-angle limit at the posture θ = ε·u (18,): the candidate's φn (6, 3) + ψ z_B
    (ψ (6,)) against r, the rotation vector of R_d·P0⁻¹ (references.swing_twist), as the largest
    |φn + ψz − r| / (½|r|² + 16 eps) over the discs, which must be ≤ 1. BCH: exp(ψz)·exp(φn) =
    exp(ψz + φn + ½ψφ z×n + O(|r|³)), so |φn + ψz − r| ≤ ½|φ||ψ| + O(|r|³) ≤ ¼|r|² + O(|r|³):
    the bound ½|r|² is that term doubled for the O(|r|³) rest; 16 eps the round-off floor of
    angles ≲ 1e−3 rad (a few roundings of O(1) rotation entries)."""
    r = st.relative_rotvec(theta, p.lordosis_rad)
    _, _, _, zB, _, _ = st.disc_angles(theta, p.lordosis_rad)
    cand = np.asarray(planar_vector) + np.asarray(twist)[:, None] * zB
    r2 = np.sum(r * r, axis=1)
    err = np.linalg.norm(cand - r, axis=1)
    bound = 0.5 * r2 + 16 * EPS
    return check(f"small-angle limit ε = {e:g}: |φn + ψz − r| / (½|r|² + 16 eps)",
                 float(np.max(err / bound)), 1.0,
                 "second-order BCH term ½ψφ(z × n) ≤ ¼|r|², doubled for the O(|r|³) rest",
                 detail=f"max |r| = {np.sqrt(r2.max()):.2e} rad, max err = {err.max():.2e}")


@outputs_10_1.checks
def checks_10_1(ctx, out):
    p = ctx.params
    res = []
    sets = (("stateo", ctx.stateo[None]), ("pango", pango_state(ctx)[None]),
            ("random", random_states()))
    for key, X in sets:
        ref = [st.disc_angles(x[:18], p.lordosis_rad) for x in X]
        phin = np.array([r[0] for r in ref]).reshape(np.shape(out[f"{key}_planar_vector"]))
        psi = np.array([r[2] for r in ref]).reshape(np.shape(out[f"{key}_twist"]))
        M = np.array([st.disc_moments(p, x[:18], x[18:]) for x in X]).reshape(
            np.shape(out[f"{key}_moments"]))
        n = "" if key != "random" else f" ({len(X)} seeded postures)"
        res += [
            compare(f"{key}: planar angle vector φ·n vs quaternion swing{n}",
                    out[f"{key}_planar_vector"], phin, TOL_ANGLE,
                    "64 eps: O(10) flops per route on entries with ≲ 10 eps, angles ≤ ~2 rad"),
            compare(f"{key}: twist ψ vs quaternion twist{n}", out[f"{key}_twist"], psi, TOL_ANGLE,
                    "64 eps: as for the planar angle"),
            compare(f"{key}: disc moments vs reference (swing–twist angles, scipy ω){n}",
                    out[f"{key}_moments"], M, TOL_MOMENT_REL,
                    "64 eps relative to max |M|: 4-term sums of K·angle and B·rate", rel=True),
        ]
    # small-angle limit: φn + ψ z_B → r, the rotation vector of R_d·P0⁻¹; BCH: exp(ψz)·exp(φn) =
    # exp(ψz + φn + ½ψφ z×n + O(|r|³)), so |φn + ψz − r| ≤ ½|φ||ψ| + O(|r|³) ≤ ¼|r|² + O(|r|³)
    X = small_states()
    for i, e in enumerate(SMALL_EPS):
        res.append(small_angle_check(p, X[i, :18], np.asarray(out["small_planar_vector"])[i],
                                     np.asarray(out["small_twist"])[i], e))
    # zero moment at the reference posture of every lordosis case (lordosis never loads a disc)
    Mref = np.asarray(out["reference_posture_moments"])
    kmax = max(max(lordosis_case(c).IKp, lordosis_case(c).IKt) for c in lordosis_cases())
    res.append(compare(f"moments at θ = 0 for all {len(lordosis_cases())} lordosis cases = 0",
                       Mref, np.zeros((len(lordosis_cases()), 6, 3)), kmax * 32 * EPS,
                       f"K·φ with φ the round-off of R1(λ_d) against R1(λ_d+1)·R1(Δλ) (≲ 32 eps); "
                       f"K ≤ {kmax:g} N·m/rad"))
    # θ̇ definition: ω_r·n is exactly dφ/dt — central difference of the reference φ along θ + tθ̇
    th, thd = ctx.stateo[:18], ctx.stateo[18:]
    phi_p = st.disc_angles(th + H_FD * thd, p.lordosis_rad)[1]
    phi_m = st.disc_angles(th - H_FD * thd, p.lordosis_rad)[1]
    res.append(compare("planar angle rate ω_r·n vs central difference dφ/dt (reference angles)",
                       out["stateo_planar_angle_rate"], (phi_p - phi_m) / (2 * H_FD), 1e-8,
                       "FD error h²|φ'''|/6 + eps·φ/h with h = 1e-5 s, |φ'''| ≲ 10 rad/s³: "
                       "≈ 2e-10 + 2e-11, ×40 margin"))
    return res


# ---- 10.2 ------------------------------------------------------------------------------------
def twist_before_planar(Q: np.ndarray) -> PlanarTwist:
    """Deliberately WRONG decomposition (for task 10.2): the twist is measured between the axes 1
    of the *unturned* plane and the body, projected on the plane's xy-plane — i.e. before the
    planar rotation is removed, the kind of mistake that left Franklin's plane misaligned."""
    pt = planar_twist(Q)
    psi = np.arctan2(Q[..., 1, 0], Q[..., 0, 0])
    return dataclasses.replace(pt, psi=psi, cos_psi=np.cos(psi), sin_psi=np.sin(psi))


def planar_about_reversed_normal(Q: np.ndarray) -> PlanarTwist:
    """Deliberately WRONG decomposition: the planar rotation about z_B × z_P (reversed normal)."""
    pt = planar_twist(Q)
    S = pt.S.copy()
    S[..., 0, 2], S[..., 1, 2], S[..., 2, 0], S[..., 2, 1] = (
        -pt.S[..., 0, 2], -pt.S[..., 1, 2], -pt.S[..., 2, 0], -pt.S[..., 2, 1])
    return dataclasses.replace(pt, S=S)


def _corrupted_kin(ctx, disc=2, shear=1e-6):
    """Kinematics at Stateo with body ``disc``'s frame sheared (axis 2 tilted towards axis 1 by
    ``shear``): not a rotation, so no pair of rotations can align the plane with it."""
    kin = kinematics(ctx.params, ctx.stateo)
    R = kin.R.copy()
    R[disc, :, 1] = R[disc, :, 1] + shear * R[disc, :, 0]
    return dataclasses.replace(kin, R=R)


def _raises(fn):
    try:
        fn()
    except SpineRefNumericalError as exc:
        return 1.0, str(exc)
    return 0.0, ""


@task("10.2", reference="residual after the two rotations ≈ round-off; plane rebuilt from the "
      "returned angles with scipy lands on the body; deliberately wrong decompositions and a "
      "sheared body frame are detected and raise", kind="identity/property")
def outputs_10_2(ctx):
    p = ctx.params
    out = {}
    for key, x in (("stateo", ctx.stateo), ("pango", pango_state(ctx)),
                   ("random", random_states())):
        r = ivd_calcs(p, kinematics(p, x))
        out[f"{key}_misalignment"] = r.misalignment
        out[f"{key}_tolerance"] = r.tolerance
        out[f"{key}_planar_vector"] = r.planar_vector
        out[f"{key}_twist"] = r.twist
    kin = kinematics(p, ctx.stateo)
    for name, dec in (("twist_before_planar", twist_before_planar),
                      ("reversed_normal", planar_about_reversed_normal)):
        r = ivd_calcs(p, kin, decompose=dec, on_misalignment="report")
        out[f"broken_{name}_misalignment"] = r.misalignment
        out[f"broken_{name}_tolerance"] = r.tolerance
        out[f"broken_{name}_raises"] = np.array(
            _raises(lambda dec=dec: ivd_calcs(p, kin, decompose=dec))[0])
    ck = _corrupted_kin(ctx)
    r = ivd_calcs(p, ck, on_misalignment="report")
    out["sheared_misalignment"] = r.misalignment
    out["sheared_tolerance"] = r.tolerance
    raised, msg = _raises(lambda: ivd_calcs(p, ck))
    out["sheared_raises"] = np.array(raised)
    out["sheared_message_names_disc_2"] = np.array(float("disc 2 (L3–L2)" in msg))
    return out


@outputs_10_2.checks
def checks_10_2(ctx, out):
    p = ctx.params
    res = []
    for key, X in (("stateo", ctx.stateo[None]), ("pango", pango_state(ctx)[None]),
                   ("random", random_states())):
        mis = np.asarray(out[f"{key}_misalignment"])
        res.append(compare(f"{key}: misalignment max |P0·S·R3(ψ) − R_d| after the two rotations",
                           mis, np.zeros(mis.shape), 160 * EPS,
                           "≈ 30 eps op count (3 products of rotations, Rodrigues from unit "
                           "vectors) ×4 margin + 32 eps pole term at φ ≤ 90°"))
        # independent: rebuild the plane from the returned angles with scipy and compare with R_d
        pv = np.asarray(out[f"{key}_planar_vector"]).reshape(len(X), 6, 3)
        tw = np.asarray(out[f"{key}_twist"]).reshape(len(X), 6)
        err = 0.0
        for i, x in enumerate(X):
            Rs = st.body_rotations(x[:18], p.lordosis_rad)
            for d in range(6):
                P0 = Rs[d + 1] * Rotation.from_euler("X", p.lordosis_rad[d] - p.lordosis_rad[d + 1])
                zB = Rs[d].apply([0, 0, 1.0])
                P2 = Rotation.from_rotvec(tw[i, d] * zB) * Rotation.from_rotvec(pv[i, d]) * P0
                err = max(err, float(np.abs(P2.as_matrix() - Rs[d].as_matrix()).max()))
        res.append(check(f"{key}: plane turned by the returned φ·n then ψ about z_B (scipy) = R_d",
                         err, 256 * EPS, "scipy rotvec→quaternion→matrix of 3 rotations, ≲ 10 eps "
                         "each, plus the returned angles' own 64 eps"))
    for name in ("twist_before_planar", "reversed_normal"):
        mis = np.asarray(out[f"broken_{name}_misalignment"])
        tol = np.asarray(out[f"broken_{name}_tolerance"])
        res.append(check_bool(f"wrong decomposition '{name}': misalignment exceeds tolerance on "
                              "every disc (Stateo has φ ≠ 0 on all discs)",
                              bool(np.all(mis > 1e3 * tol)),
                              detail=f"min misalignment {mis.min():.3e}, tol ≤ {tol.max():.2e}"))
        res.append(check_bool(f"wrong decomposition '{name}': ivd_calcs raises "
                              "SpineRefNumericalError", bool(out[f"broken_{name}_raises"] == 1.0)))
    mis = np.asarray(out["sheared_misalignment"])
    tol = np.asarray(out["sheared_tolerance"])
    res.append(check_bool("sheared body-2 frame (1e-6): discs 2 (body 2 on L3) and 1 (L1 on the "
                          "plane of body 2) misaligned by ≈ 1e-6, the other discs aligned",
                          bool(mis[2] > 0.5e-6 and mis[2] < 2e-6 and mis[1] > tol[1]
                               and np.all(np.delete(mis, [1, 2]) <= np.delete(tol, [1, 2]))),
                          detail=f"misalignment per disc {np.array2string(mis, precision=2)}"))
    res.append(check_bool("sheared body frame: ivd_calcs raises SpineRefNumericalError naming the "
                          "disc", bool(out["sheared_raises"] == 1.0
                                       and out["sheared_message_names_disc_2"] == 1.0)))
    return res
