"""Independent reference for the disc angles (tasks 10.1, 10.2): quaternion swing–twist.

Nothing here uses spine_ref's rotation code or the ivd_calcs decomposition. Body rotations come
from scipy's intrinsic Euler angles ('XYZ' = R1·R2·R3, docs/model.md §1), angular velocities from the
angle-rate definition of docs/model.md §1 evaluated with scipy rotations, and the planar/twist angles from
the textbook swing–twist split of a unit quaternion (twist = projection of the quaternion on the
twist axis, swing = the rest), not from the cross-product/Rodrigues construction of the thesis.

Relative rotation of disc d in plane coordinates: Q = P0⁻¹·R_d with P0 = R_{d+1}·R1(λ_d − λ_{d+1}).
Split Q = swing ⊗ twist, twist about e3 (applied first): with q = (x, y, z, w),
twist = normalise(0, 0, z, w), ψ = 2·atan2(z, w) wrapped to (−π, π], swing = q ⊗ twist⁻¹, whose
rotation vector (axis ⊥ e3) mapped into N is φ·n.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def body_rotations(theta, lordosis_rad) -> list:
    """[Rotation] of bodies 0..6 (N ← body) for one posture θ (18,), docs/model.md §1."""
    th = np.asarray(theta, dtype=float).reshape(6, 3)
    lam = np.asarray(lordosis_rad, dtype=float)
    out = [Rotation.from_euler("XYZ", [lam[b] + th[b, 0], th[b, 1], th[b, 2]]) for b in range(6)]
    out.append(Rotation.from_euler("X", lam[6]))
    return out


def body_omegas(theta, thetad, lordosis_rad) -> np.ndarray:
    """ω_b (6, 3), rad/s in N: q̇1·e1 + q̇2·R1(λ+q1)·e2 + q̇3·R1(λ+q1)·R2(q2)·e3 (docs/model.md §1)."""
    th = np.asarray(theta, dtype=float).reshape(6, 3)
    thd = np.asarray(thetad, dtype=float).reshape(6, 3)
    lam = np.asarray(lordosis_rad, dtype=float)
    out = np.zeros((6, 3))
    for b in range(6):
        r1 = Rotation.from_euler("X", lam[b] + th[b, 0])
        r12 = r1 * Rotation.from_euler("Y", th[b, 1])
        out[b] = (thd[b, 0] * np.array([1.0, 0, 0]) + thd[b, 1] * r1.apply([0, 1.0, 0])
                  + thd[b, 2] * r12.apply([0, 0, 1.0]))
    return out


def swing_twist(q: Rotation, axis=(0.0, 0.0, 1.0)):
    """Split ``q`` = swing ⊗ twist with the twist about ``axis`` (unit). Returns (swing Rotation,
    twist angle ψ ∈ (−π, π])."""
    a = np.asarray(axis, dtype=float)
    x, y, z, w = q.as_quat()          # scalar last
    v = np.array([x, y, z])
    p = float(v @ a)
    if w < 0:                          # canonical hemisphere: w ≥ 0
        w, p = -w, -p
    psi = 2.0 * np.arctan2(p, w)
    if psi > np.pi:
        psi -= 2 * np.pi
    twist = Rotation.from_rotvec(psi * a)
    swing = q * twist.inv()
    return swing, psi


def disc_angles(theta, lordosis_rad):
    """Reference disc angles for one posture: planar vector φ·n (6, 3) in N, planar angle φ (6,),
    twist ψ (6,), twist axis z_B (6, 3), dummy planes P0 [Rotation], bodies [Rotation]."""
    lam = np.asarray(lordosis_rad, dtype=float)
    Rs = body_rotations(theta, lam)
    phin = np.zeros((6, 3))
    psi = np.zeros(6)
    zB = np.zeros((6, 3))
    planes = []
    for d in range(6):
        P0 = Rs[d + 1] * Rotation.from_euler("X", lam[d] - lam[d + 1])
        planes.append(P0)
        Q = P0.inv() * Rs[d]
        swing, psi[d] = swing_twist(Q)
        phin[d] = P0.apply(swing.as_rotvec())
        zB[d] = Rs[d].apply([0, 0, 1.0])
    return phin, np.linalg.norm(phin, axis=1), psi, zB, planes, Rs


def disc_moments(params, theta, thetad):
    """Reference disc moments (6, 3) N·m on body d, with the damping law of decision A-10.1:
    M = −[IKp·φn + IKt·ψ·z_B + IDp·ω_⊥ + IDt·(ω_r·z_B)·z_B], ω_r = ω_d − ω_{d+1}."""
    lam = params.lordosis_rad
    phin, _, psi, zB, _, _ = disc_angles(theta, lam)
    om = np.vstack([body_omegas(theta, thetad, lam), np.zeros(3)])
    w = om[:6] - om[1:]
    tw = np.sum(w * zB, axis=1)
    wperp = w - tw[:, None] * zB
    M = -(params.IKp * phin + params.IKt * psi[:, None] * zB + params.IDp * wperp
          + params.IDt * tw[:, None] * zB)
    return M * (1.0 if params.IVD else 0.0)


def relative_rotvec(theta, lordosis_rad) -> np.ndarray:
    """Rotation vector (6, 3), in N, of R_d·P0⁻¹ (body d relative to its dummy plane) — what the
    planar and twist angle vectors tend to in the small-angle limit."""
    lam = np.asarray(lordosis_rad, dtype=float)
    Rs = body_rotations(theta, lam)
    out = np.zeros((6, 3))
    for d in range(6):
        P0 = Rs[d + 1] * Rotation.from_euler("X", lam[d] - lam[d + 1])
        out[d] = (Rs[d] * P0.inv()).as_rotvec()
    return out
