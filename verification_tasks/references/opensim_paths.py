"""Third-party reference for muscle path lengths and lengthening speeds (task 7.1): the trunk
rebuilt as an OpenSim 4.6 Model in memory and every muscle a PathActuator whose GeometryPath runs
through the muscle's points in geometric order.

Construction (docs/conventions.md frames; nothing from spine_ref's kinematics is used):

* ground = N; body ``pelvis`` welded to ground, orientation R1(λ_pelvis), origin at 0.
* bodies L5 … L1 and ``body0``, each on a CustomJoint to the body below whose three rotation
  TransformAxes are X, Y, Z with identity (linear, slope 1) functions: the joint rotation is then
  R1(a)·R2(b)·R3(c) with body-fixed successive axes (checked in the tests against a direct
  evaluation). The joint frame in the parent is at (0, 0, spacing of the parent) (pelvis: Lp),
  in the child at its origin, both unrotated, so OpenSim's own chain gives
  O_{b-1} = O_b + R_b·[0, 0, L_b].
* the state: for a given θ our absolute rotations R_b = R1(λ_b + q1)·R2(q2)·R3(q3) are formed
  here from the definition, the relative rotation R_parentᵀ·R_b is decomposed into the joint's
  X-Y-Z angles (atan2/asin) and those are the coordinate values. The coordinate speeds are the
  exact X-Y-Z angle rates: Ṙ_b by complex step along θ + i·h·θ̇ (h = 1e-30, exact to round-off),
  the relative body-frame angular velocity Ω = R_relᵀ·Ṙ_rel (skew part), and the angle rates from
  Ω = [Rz(c)ᵀRy(b)ᵀe1 | Rz(c)ᵀe2 | e3]·(ȧ, ḃ, ċ).
* each muscle: a PathActuator with one PathPoint per point, on the point's body frame, with the
  body-fixed coordinates of the text transcription (verification_tasks/references/text_anatomy.py;
  lordosis is in R_b, not in the coordinates). ML = ``getLength``, MV = ``getLengtheningSpeed``
  after ``realizeVelocity``.

OpenSim API notes (4.6 Python wheels): ``TransformAxis.setFunction`` (takes ownership of a
Python-owned Function) segfaults in the CustomJoint constructor; ``set_function`` (copies) works.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from spine_ref.base.opensim_log import import_opensim

from ..registry import compare
from .text_anatomy import paths as text_paths

from .opensim_runner import (BODY_NAMES, EPS, absolute_rotations,  # noqa: F401  (re-exported)
                              joint_coordinates, xyz_angles)


# ---- the OpenSim model -----------------------------------------------------------------------
def _muscle_paths(muscle_file):
    """name → [(xyz, body), …] geometric order. None: the text transcription; a dict: as given;
    a MuscleFile: its geometric paths."""
    if muscle_file is None:
        return text_paths()
    if isinstance(muscle_file, dict):
        return muscle_file
    return {n: [(tuple(map(float, p)), int(b)) for p, b in
                zip(muscle_file.geometric_path(i), muscle_file.geometric_bodies(i))]
            for i, n in enumerate(muscle_file.names)}


class OsimSpine:
    """An OpenSim Model of the chain plus its working State. ``names`` the muscles in order."""

    def __init__(self, params, muscle_file=None):
        osim = import_opensim()

        self.params = params
        mp = _muscle_paths(muscle_file)
        self.names = tuple(mp)
        m = osim.Model()
        m.setName("spine_ref_opensim_paths")
        m.setGravity(osim.Vec3(0, 0, 0))
        bodies = {}
        for b in (6, 5, 4, 3, 2, 1, 0):
            body = osim.Body(BODY_NAMES[b], 1.0, osim.Vec3(0, 0, 0),
                             osim.Inertia(1e-3, 1e-3, 1e-3))
            m.addBody(body)
            bodies[b] = body
        lam6 = float(params.lordosis_rad[6])
        m.addJoint(osim.WeldJoint("ground_pelvis", m.getGround(), osim.Vec3(0, 0, 0),
                                  osim.Vec3(lam6, 0, 0), bodies[6], osim.Vec3(0, 0, 0),
                                  osim.Vec3(0, 0, 0)))
        spacing = {6: float(params.Lp), **{b: float(params.spacings[b]) for b in range(6)}}
        self.coord_names = []
        for b in (5, 4, 3, 2, 1, 0):
            st = osim.SpatialTransform()
            names = [f"{BODY_NAMES[b]}_{ax}" for ax in "xyz"]
            for i, axis in enumerate([(1, 0, 0), (0, 1, 0), (0, 0, 1)]):
                ta = st.updTransformAxis(i)
                ta.setCoordinateNames(osim.ArrayStr(names[i], 1))
                ta.setAxis(osim.Vec3(*axis))
                ta.set_function(osim.LinearFunction(1.0, 0.0))
            m.addJoint(osim.CustomJoint(f"{BODY_NAMES[b + 1]}_{BODY_NAMES[b]}", bodies[b + 1],
                                        osim.Vec3(0, 0, spacing[b + 1]), osim.Vec3(0, 0, 0),
                                        bodies[b], osim.Vec3(0, 0, 0), osim.Vec3(0, 0, 0), st))
            self.coord_names.append(names)
        self.actuators = []
        for name, path in mp.items():
            act = osim.PathActuator()
            act.setName(name)
            for k, (xyz, b) in enumerate(path):
                act.addNewPathPoint(f"{name}_p{k}", bodies[int(b)], osim.Vec3(*map(float, xyz)))
            m.addForce(act)
            self.actuators.append(act)
        self.state = m.initSystem()
        self.model = m
        self.bodies = bodies
        cs = m.getCoordinateSet()
        # coord_names were appended for bodies 5..0; index them by body
        self.coords = {b: [cs.get(n) for n in self.coord_names[5 - b]] for b in range(6)}

    def set_state(self, theta, thetad=None):
        q, qd = joint_coordinates(self.params, theta, thetad)
        s = self.state
        for b in range(6):
            for i, c in enumerate(self.coords[b]):
                c.setValue(s, float(q[b, i]), False)
                c.setSpeedValue(s, 0.0 if qd is None else float(qd[b, i]))
        if qd is None:
            self.model.realizePosition(s)
        else:
            self.model.realizeVelocity(s)

    def body_pose(self, b):
        """(R, O) of body b in ground from OpenSim (after set_state)."""
        T = self.bodies[b].getTransformInGround(self.state)
        R, p = T.R(), T.p()
        return (np.array([[R.get(i, j) for j in range(3)] for i in range(3)]),
                np.array([p.get(i) for i in range(3)]))

    def lengths(self, theta, thetad=None):
        self.set_state(theta, thetad)
        s = self.state
        ML = np.array([a.getLength(s) for a in self.actuators])
        if thetad is None:
            return ML
        return ML, np.array([a.getLengtheningSpeed(s) for a in self.actuators])


def build_osim_model(params, muscle_file=None) -> OsimSpine:
    """The OpenSim model (``.model``, an ``opensim.Model``; ``.state``) of the chain with its 90
    PathActuators. ``muscle_file``: None (text transcription), a MuscleFile, or a dict
    name → [(xyz, body), …] in geometric order."""
    return OsimSpine(params, muscle_file)


@lru_cache(maxsize=4)
def _cached(params):
    return build_osim_model(params)


def opensim_lengths(params, theta, thetad=None, *, osim_model: OsimSpine | None = None):
    """ML (90,) m from OpenSim; with ``thetad`` also MV (90,) m/s (``getLengtheningSpeed`` with
    exact coordinate speeds). Muscles in the order of muscle_paths.csv (= model.names)."""
    om = osim_model if osim_model is not None else _cached(params)
    return om.lengths(np.asarray(theta, dtype=float)[:18],
                      None if thetad is None else np.asarray(thetad, dtype=float)[:18])


# ---- tolerances and the checks for task 7.1 --------------------------------------------------
# Round-off budget: the extracted joint angles carry a few ulp (≲ 4 eps rad) each; a point at
# ≤ 0.8 m from the pelvis sits at the end of ≤ 7 rotations (6 joints + weld), so its position in
# N is off by ≲ 7·(4 eps·0.8 m) + 7 products of ≲ 1 m ≈ 30 eps m; a segment uses 2 points and a
# path has ≤ 7 segments: ≲ 7·2·30 eps ≈ 420 eps ≈ 9e-14 m. Take 500 eps.
TOL_ML = 500 * EPS
TOL_ML_REASON = ("≤ 7 segments × 2 end points, each ≲ 30 ulp of 1 m after 7 chained rotations "
                 "from atan2-extracted joint angles (≲ 4 ulp each)")
# Speeds: the same chain with angular rates |ω| ≲ 3 rad/s (θ̇ ∈ (0, 1), ≤ 6 summed) and the
# 3×3 Euler-rate solve (condition ≲ 1/cos b ≲ 2): ≲ 3·2·(the length budget) ≈ 3000 eps.
TOL_MV = 3000 * EPS
TOL_MV_REASON = ("length round-off budget × |ω| ≲ 3 rad/s × cond(Euler-rate matrix) ≲ 2; "
                 "coordinate speeds exact (complex step, no truncation error)")


def opensim_checks_7_1(ctx, out) -> list:
    """Task 7.1, third-party engine: the port's ``out["ML"], out["MV"]`` at ctx.stateo vs OpenSim."""
    om = _cached(ctx.params)
    names = tuple(getattr(ctx.model, "names", om.names))
    x = np.asarray(ctx.stateo, dtype=float)
    ML, MV = om.lengths(x[:18], x[18:36])
    idx = [om.names.index(n) for n in names]
    return [
        compare("ML vs OpenSim 4.6 GeometryPath.getLength", out["ML"], ML[idx], TOL_ML,
                TOL_ML_REASON),
        compare("MV vs OpenSim 4.6 getLengtheningSpeed", out["MV"], MV[idx], TOL_MV,
                TOL_MV_REASON),
    ]
