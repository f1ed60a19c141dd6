"""Rotated muscle anatomy, lengths and velocities — port of ``rotate_anatomy_sym.mlx``
(SPEC §3; tasks 6.1, 7.1, 7.2).

Ma: each point p on body b → R_b·p + O_b (same 90 × 35 layout as M, body and PCSA/tendon columns
kept). ML = Σ segment lengths along the geometric path; MV = dML/dt = Σ (v_end − v_start)·u over
segments (u the segment's unit vector).
"""
from __future__ import annotations

import numpy as np

from .kinematics import Kinematics, point_jacobian, point_kinematics, points_component_major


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

    A segment of zero length (a path through the same point twice) gives NaN in MV and ∂ML/∂θ
    rather than a silently wrong number.
    """
    posT, velT = points_component_major(kin, model.path_points, model.path_groups)
    a, b = model.seg_a, model.seg_b
    d = np.take(posT, b, axis=-1) - np.take(posT, a, axis=-1)       # (..., 3, S)
    dv = np.take(velT, b, axis=-1) - np.take(velT, a, axis=-1)
    ell = np.sqrt(d[..., 0, :] ** 2 + d[..., 1, :] ** 2 + d[..., 2, :] ** 2)
    sdot = (dv[..., 0, :] * d[..., 0, :] + dv[..., 1, :] * d[..., 1, :]
            + dv[..., 2, :] * d[..., 2, :]) / ell
    S = model.segment_sum
    ML = ell @ S
    MV = sdot @ S
    if not jacobian:
        return ML, MV
    J = point_jacobian(kin, model.path_points, model.path_bodies, model.path_groups)
    u = np.swapaxes(d, -1, -2) / ell[..., None]                     # (..., S, 3)
    dJ = np.take(J, b, axis=-3) - np.take(J, a, axis=-3)
    dl = np.einsum("...si,...sij->...sj", u, dJ)  # (..., S, 18)
    dMLdq = S.T @ dl  # (..., 90, 18)
    return ML, MV, dMLdq

