"""Rotation matrices of the bodies — port of ``rotationmatrices.mlx`` (SPEC §1; task 4.1).

``R_N_b`` maps body-b coordinates into N:  R_b = R1(λ_b + q1_b)·R2(q2_b)·R3(q3_b)  for the moving
bodies b = 0..5 (absolute angles against N, counter-clockwise positive), R_6 = R1(λ_pelvis) for
the fixed pelvis. All functions take leading batch dimensions.
"""
from __future__ import annotations

import numpy as np


def elementary(axis: int, t: np.ndarray) -> np.ndarray:
    """R1/R2/R3 (axis = 1, 2, 3) of angles ``t`` (any shape), shape t.shape + (3, 3)."""
    t = np.asarray(t, dtype=float)
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    if axis == 1:
        rows = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == 2:
        rows = [[c, z, s], [z, o, z], [-s, z, c]]
    elif axis == 3:
        rows = [[c, -s, z], [s, c, z], [z, z, o]]
    else:
        raise ValueError(f"axis must be 1, 2 or 3, got {axis}")
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _elementary_and_derivative(axis: int, t: np.ndarray):
    """(R_axis(t), dR_axis/dt), each t.shape + (3, 3)."""
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    if axis == 1:
        R = [[o, z, z], [z, c, -s], [z, s, c]]
        D = [[z, z, z], [z, -s, -c], [z, c, -s]]
    elif axis == 2:
        R = [[c, z, s], [z, o, z], [-s, z, c]]
        D = [[-s, z, c], [z, z, z], [-c, z, -s]]
    else:
        R = [[c, -s, z], [s, c, z], [z, z, o]]
        D = [[-s, -c, z], [c, -s, z], [z, z, z]]
    st = lambda m: np.stack([np.stack(r, axis=-1) for r in m], axis=-2)  # noqa: E731
    return st(R), st(D)


def rotationmatrices(theta: np.ndarray, lordosis_rad: np.ndarray, thetad: np.ndarray | None = None):
    """Body rotation matrices, their angle partials and time derivatives.

    Parameters
    ----------
    theta : (..., 18) absolute angles, rad, ordered body 0 (q1, q2, q3) … body 5.
    lordosis_rad : (7,) segmental lordosis λ, body 0, L1..L5, pelvis.
    thetad : (..., 18) angle rates, rad/s (optional).

    Returns
    -------
    R : (..., 7, 3, 3) ``R_N_b`` (index 6 = pelvis).
    dRdq : (..., 6, 3, 3, 3) ∂R_b/∂q_{b,k} (body b, own angle k = 0..2).
    dR : (..., 7, 3, 3) dR_b/dt = Σ_k ∂R_b/∂q_k · q̇_k (pelvis rows zero), or None without thetad.
    """
    theta = np.asarray(theta, dtype=float)
    lam = np.asarray(lordosis_rad, dtype=float)
    q = theta.reshape(theta.shape[:-1] + (6, 3))
    a1 = q[..., 0] + lam[:6]
    R1, D1 = _elementary_and_derivative(1, a1)
    R2, D2 = _elementary_and_derivative(2, q[..., 1])
    R3, D3 = _elementary_and_derivative(3, q[..., 2])
    R12 = R1 @ R2
    R = R12 @ R3
    dRdq = np.stack([D1 @ R2 @ R3, R1 @ D2 @ R3, R12 @ D3], axis=-3)
    Rp = np.broadcast_to(elementary(1, lam[6]), theta.shape[:-1] + (1, 3, 3))
    Rall = np.concatenate([R, Rp], axis=-3)
    dR = None
    if thetad is not None:
        qd = np.asarray(thetad, dtype=float).reshape(theta.shape[:-1] + (6, 3))
        dRm = np.einsum("...bkij,...bk->...bij", dRdq, qd)
        dR = np.concatenate([dRm, np.zeros(theta.shape[:-1] + (1, 3, 3))], axis=-3)
    return Rall, dRdq, dR


def angular_velocity_map(theta: np.ndarray, lordosis_rad: np.ndarray) -> np.ndarray:
    """W_b, shape (..., 6, 3, 3): ω_b (in N) = W_b · q̇_b, columns e1, R1(λ+q1)·e2, R1·R2·e3
    (SPEC §1 angle order). Also the partial velocities ∂ω_b/∂q̇_{b,k} (task 9.4)."""
    theta = np.asarray(theta, dtype=float)
    lam = np.asarray(lordosis_rad, dtype=float)
    q = theta.reshape(theta.shape[:-1] + (6, 3))
    a1 = q[..., 0] + lam[:6]
    c1, s1 = np.cos(a1), np.sin(a1)
    c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
    o, z = np.ones_like(c1), np.zeros_like(c1)
    col1 = np.stack([o, z, z], axis=-1)
    col2 = np.stack([z, c1, s1], axis=-1)
    col3 = np.stack([s2, -s1 * c2, c1 * c2], axis=-1)
    return np.stack([col1, col2, col3], axis=-1)
