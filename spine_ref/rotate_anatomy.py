"""Rotated muscle anatomy, lengths and velocities — port of ``rotate_anatomy_sym.mlx``
(SPEC §3; tasks 6.1, 7.1, 7.2).

Ma: each point p on body b → R_b·p + O_b (same 90 × 35 layout as M, body and PCSA/tendon columns
kept). ML = Σ segment lengths along the geometric path; MV = dML/dt = Σ (v_end − v_start)·u over
segments (u the segment's unit vector).
"""
from __future__ import annotations

import numpy as np

from .kinematics import Kinematics, point_kinematics


def rotate_anatomy(model, kin: Kinematics) -> np.ndarray:
    """Ma, shape (..., 90, 35): M with every point rotated into N (m). Padding slots stay zero."""
    M = model.M
    Ma = np.broadcast_to(M, kin.batch_shape + M.shape).copy()
    for s in range(8):
        cols = slice(1 + 4 * s, 4 + 4 * s)
        used = M[:, 0] > s
        if not np.any(used):
            continue
        pts = M[used, cols]
        bods = np.rint(M[used, 4 + 4 * s]).astype(int)
        pos, _ = point_kinematics(kin, pts, bods)
        Ma[..., used, cols] = pos
    return Ma


def muscle_lengths(model, kin: Kinematics, *, jacobian: bool = False):
    """ML (..., 90) m and MV (..., 90) m/s; with ``jacobian`` also ∂ML/∂θ (..., 90, 18)
    (= the muscle's moment arms with sign: a muscle of tension F contributes Q = −F·∂ML/∂θ).

    Segments of zero length are an error of the anatomy (a path through the same point twice)
    and give NaN here rather than a silently wrong number.
    """
    out = point_kinematics(kin, model.path_points, model.path_bodies, jacobian=jacobian)
    pos, vel = out[0], out[1]
    d = pos[..., model.seg_b, :] - pos[..., model.seg_a, :]
    ell = np.sqrt(np.einsum("...si,...si->...s", d, d))
    with np.errstate(invalid="ignore", divide="ignore"):
        u = d / ell[..., None]
    dv = vel[..., model.seg_b, :] - vel[..., model.seg_a, :]
    sdot = np.einsum("...si,...si->...s", dv, u)
    n = model.n_muscles
    S = model.segment_sum
    ML = ell @ S
    MV = sdot @ S
    if not jacobian:
        return ML, MV
    J = out[2]
    dJ = J[..., model.seg_b, :, :] - J[..., model.seg_a, :, :]
    dl = np.einsum("...si,...sij->...sj", u, dJ)  # (..., S, 18)
    dMLdq = np.einsum("...sj,sm->...mj", dl, S)
    assert dMLdq.shape[-2] == n
    return ML, MV, dMLdq

