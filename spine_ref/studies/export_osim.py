"""The trunk model as an OpenSim 4.x model (``spine-ref export-osim``; issue 11, docs/opensim.md).

Reads a :class:`~spine_ref.model.model.Model` (and optionally the optimal activations of a scenario) and
writes a ``.osim`` file with, in OpenSim's own classes:

* **ground and pelvis** — OpenSim's ground is y-up (x anterior, y up, z right); the port's N is
  axis 1 right, 2 anterior, 3 up (docs/model.md §1). A point p_N is ``A·p_N`` in ground with the proper
  rotation ``A`` = :data:`N_TO_GROUND` (rows e2, e3, e1). The pelvis is welded to ground with the
  orientation ``A·R1(λ_pelvis)``.
* **six moving bodies** (``body0``, ``L1`` … ``L5``), body frame = the port's body frame (origin
  at the inferior connection point, axes with the lordosis turned in), mass m_b, centre of mass
  ``com_body`` and the principal inertias about the COM of docs/model.md §2 (``Body`` stores the inertia
  about the COM in body axes).
* **joints** — body b hangs from the body below (b + 1) on a ``CustomJoint`` whose parent frame
  sits at (0, 0, L_{b+1}) of the body below (pelvis: Lp) *turned by R1(λ_b − λ_{b+1})* — the disc's
  dummy plane P0 of docs/model.md §6 — and whose child frame is body b's origin. Its three rotation axes X,
  Y, Z with identity functions give the joint rotation R1(a)·R2(b)·R3(c) (successive, body-fixed).

  Mapping (port → OpenSim), for every posture:  (a, b, c)_b = XYZ angles of
  ``P0ᵀ·R_b = R1(λ_b − λ_{b+1})ᵀ·R_{b+1}ᵀ·R_b``, with R_b = R1(λ_b + q1)·R2(q2)·R3(q3) the port's
  ABSOLUTE rotations. At the reference posture θ = 0 every OpenSim coordinate is 0. Speeds: with
  Ω = R_bᵀ(ω_b − ω_{b+1}) the relative angular velocity in body b's axes,
  Ω = [R3(c)ᵀR2(b)ᵀe1 | R3(c)ᵀe2 | e3]·(ȧ, ḃ, ċ). Hence u = T(θ)·θ̇ with T = ∂q_osim/∂θ, and the
  port's quantities follow from OpenSim's as Mm = TᵀM_osimT, Gm = TᵀG_osim, Q = TᵀQ_osim (same
  kinetic and potential energy and virtual power). :func:`osim_coordinates` evaluates the map.
* **muscles** — one ``PathActuator`` per fascicle, named as the port's, ``optimal_force`` =
  fmax = 46 N/cm²·PCSA, controls in [0, 1], one ``PathPoint`` per path point (origin → nodes →
  terminal) on that point's own body with its body-fixed coordinates: tension fmax·u (u the
  control = activation α0). With ``stiffness`` (:class:`MuscleStiffness`, needs the activations)
  each muscle also gets an ``ExpressionBasedPathForce`` ``<muscle>_stiffness`` along the same
  path points, resting length x0 (the muscle's length at the reference posture), two-sided
  (``clamp_stretch`` false), tension k·(l − x0) + c·l̇ with k = G·fmax·α0/x0, c = B·fmax·α0/x0.
  The muscle's total tension is then fmax·α0·[1 + G(x − x0)/x0 + B·ẋ/x0]: the port's law
  (docs/model.md §7) exactly for G = q, B = b (``intrinsic``), and the linearisation at τ = 0 of the
  reflex law α(t) = α0[1 + Gp(x − x0)/x0 + Gd·ẋ/x0] times it for G = q + Gp, B = b + Gd
  (``reflex``, the default: what the stability constraint counts, Ji + Jd). At the reference
  posture the springs carry nothing (l = x0, l̇ = 0): the equilibrium is unchanged. (A
  ``PathSpring`` does not serve: its stretch is clamped at 0 below the resting length — one-sided
  at l = x0 — and its damping multiplies the stretch, tension = K·stretch·(1 + D·l̇), so there is
  none at l = x0.)
* **discs** — one ``BushingForce`` per disc between the joint's two frames (the dummy plane and
  body b), rotational stiffness (IKp, IKp, IKt) and damping (IDp, IDp, IDt), no translational
  terms (the joint allows no translation). OpenSim's law: with the frames' relative rotation as
  X-Y-Z body-fixed angles q_E (= the joint coordinates), the generalised forces on q_E are
  −K·q_E − D·q̇_E (converted to a moment by virtual power). The port's law (ivd_calcs.py):
  M = −[IKp·φn + IKt·ψz + IDp·ω⊥ + IDt·(ω_r·z)z] with the swing–twist angles. Both vanish at
  θ = 0, have the same stiffness matrix there (∂/∂θ equal) and the same damping at θ = 0 for any
  θ̇ (q_E = 0 ⇒ q̇_E = relative angular velocity in the plane's axes); they differ at second order
  in the angles (XYZ angles vs swing–twist, and the angle-rate map away from q_E = 0).
* **load** — one force per E row, named ``load_<name>``: a ``PrescribedForce`` on the origin
  point's body at the body-fixed origin point, ``dead`` = constant force in ground (the
  reference-posture direction, rotated by A), ``follower`` with both points on one body = constant
  force in that body's axes; a ``follower`` whose terminal is on another body (e.g. reading
  ``towards_pelvis``) pulls the origin towards that moving point — exported as a two-point
  ``PathActuator`` of constant tension (optimal force = magnitude, control 1 from the
  ``load_tension`` PrescribedController), i.e. a cable.
* **activations** — if given, a ``PrescribedController`` with the constant optimal activation of
  every actuator, and the files ``<stem>_controls.sto`` (actuator controls) and
  ``<stem>_states.sto`` (coordinate values and speeds at the reference posture, all 0).

Not represented (no OpenSim counterpart): the reflex delay (the reflex's stiffness and damping
enter at zero delay only, linearised, with the activations fixed at the optimum), the stability
constraint of the optimisation (only its result, the activations, is exported).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..base.errors import SpineRefInputError
from ..base.files import atomic_write
from ..frames.kinematics import kinematics
from ..physics.musclemodel import rest_lengths
from ..base.opensim_log import import_opensim
from ..analysis.optimize import optimize
from ..frames.rotateforce import dead_directions
from ..frames.rotationmatrices import elementary
from ..pipeline.spine_main import build_problem, scenario_model

#: OpenSim body names of bodies 0..6 (the port's body indices).
BODY_NAMES = ("body0", "L1", "L2", "L3", "L4", "L5", "pelvis")
#: p_ground = N_TO_GROUND @ p_N: ground x = N axis 2 (anterior), y = N axis 3 (up), z = N axis 1.
N_TO_GROUND = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
#: Joint rotation axes of every CustomJoint (X, Y, Z of the parent frame, successive).
AXES = ("x", "y", "z")


def joint_name(b: int) -> str:
    """Name of the joint of moving body b (0..5) to the body below, e.g. ``L1_body0``."""
    return f"{BODY_NAMES[b + 1]}_{BODY_NAMES[b]}"


def coordinate_names(b: int) -> tuple:
    """OpenSim coordinate names of body b's joint: ``<body>_x``, ``_y``, ``_z``."""
    return tuple(f"{BODY_NAMES[b]}_{ax}" for ax in AXES)


def _Rx(t):
    """R1(t) (docs/model.md §1)."""
    return elementary(1, t)


def xyz_body_fixed(R) -> np.ndarray:
    """(a, b, c) with R = R1(a)·R2(b)·R3(c) (OpenSim's X-Y-Z body-fixed orientation), |b| < π/2.
    Shape (..., 3, 3) → (..., 3)."""
    R = np.asarray(R)
    a = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    b = np.arctan2(R[..., 0, 2], np.hypot(R[..., 1, 2], R[..., 2, 2]))
    c = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.stack([a, b, c], axis=-1)


def osim_coordinates(params, theta, thetad=None):
    """The port's absolute angles θ (18,) rad (and rates θ̇ (18,) rad/s) → the exported model's
    joint coordinates q (6, 3) rad and speeds u (6, 3) rad/s, row b = body b's joint
    (``coordinate_names(b)``). See the module docstring for the map. Raises SpineRefInputError
    within ~0.1° of the joint's gimbal lock (|b| = 90°)."""
    params = getattr(params, "params", params)
    th = np.asarray(theta, dtype=float).reshape(18)
    thd = np.zeros(18) if thetad is None else np.asarray(thetad, dtype=float).reshape(18)
    kin = kinematics(params, np.concatenate([th, thd]), partials=False)
    lam = params.lordosis_rad
    R = kin.R
    q = np.zeros((6, 3))
    u = np.zeros((6, 3))
    for b in range(6):
        Qb = (R[b + 1] @ _Rx(lam[b] - lam[b + 1])).T @ R[b]
        if abs(Qb[0, 2]) > 1 - 1e-6:
            raise SpineRefInputError(f"body {b}: the joint rotation is at the gimbal lock of "
                                     "OpenSim's X-Y-Z CustomJoint (middle angle ±90°)",
                                     parameter="theta")
        q[b] = xyz_body_fixed(Qb)
        w_rel = kin.omega[b] - (kin.omega[b + 1] if b < 5 else 0.0)
        Om = R[b].T @ w_rel
        _, bb, cc = q[b]
        cb, sb, c3, s3 = np.cos(bb), np.sin(bb), np.cos(cc), np.sin(cc)
        # columns: R3(c)ᵀR2(b)ᵀe1, R3(c)ᵀe2, e3
        E = np.array([[cb * c3, s3, 0.0], [-cb * s3, c3, 0.0], [sb, 0.0, 1.0]])
        u[b] = np.linalg.solve(E, Om)
    return q, u


# ---------------------------------------------------------------------------------------------
def _muscle_points(model, m: int):
    """[(xyz, body), …] of muscle m in geometric order (origin → nodes → terminal)."""
    segs = np.flatnonzero(np.asarray(model.seg_muscle) == m)
    idx = [int(model.seg_a[segs[0]])] + [int(model.seg_b[k]) for k in segs]
    return [(tuple(map(float, model.path_points[i])), int(model.path_bodies[i])) for i in idx]


def _load_forces(model):
    """[(name, body, point body-fixed (3,), force (3,), in_ground)] of the model's loads;
    in_ground None: force = (terminal body, terminal point, magnitude) of a cable load."""
    out = []
    if len(model.E) == 0:
        return out
    dead = dead_directions(model)
    for i, kind in enumerate(model.load_kinds):
        (bo, bt) = (int(x) for x in model.load_bodies[i])
        po, pt = model.load_points[i]
        mag = float(model.load_magnitudes_N[i])
        name = str(model.load_names[i]) if i < len(model.load_names) else f"load{i}"
        if bo == 6:
            continue   # a load on the fixed pelvis does nothing (as in the port)
        if kind == "dead":
            out.append((name, bo, po, mag * (N_TO_GROUND @ dead[i]), True))
        elif kind == "follower" and bt == bo:
            d = np.asarray(pt, float) - np.asarray(po, float)
            n = np.linalg.norm(d)
            out.append((name, bo, po, mag * d / n if n > 0 else np.zeros(3), False))
        elif kind == "follower":
            # pulls the origin point towards a point of another body: a two-point path of
            # constant tension (a cable), exported as a PathActuator
            out.append((name, bo, po, (bt, np.asarray(pt, float), mag), None))
        else:
            raise SpineRefInputError(f"load {name!r}: unknown kind {kind!r}", parameter="load_kinds")
    return out


#: ``--stiffness`` of ``spine-ref export-osim``: which muscle stiffness and damping the export
#: carries (``None`` = what the optimisation's stability constraint counts at τ = 0).
STIFFNESS_MODES = ("reflex", "intrinsic", "none")


@dataclass(frozen=True)
class MuscleStiffness:
    """Gains of the muscles' stiffness and damping elements (docs/opensim.md "The muscle force
    law"): per muscle m, stiffness k_m = G_m·fmax_m·α_m/x0_m (N/m) and damping
    c_m = B_m·fmax_m·α_m/x0_m (N·s/m), G = q (+ Gp), B = b (+ Gd). ``G``, ``B`` scalars or (90,);
    ``x0`` (90,) m the rest lengths (the lengths at the reference posture); ``mode`` its name."""

    G: object
    B: object
    x0: np.ndarray
    mode: str = "reflex"

    def coefficients(self, fmax_N, alpha):
        """(k (90,) N/m, c (90,) N·s/m) at activations ``alpha``."""
        F0 = np.asarray(fmax_N, float) * np.asarray(alpha, float)
        x0 = np.asarray(self.x0, float)
        return (np.broadcast_to(np.asarray(self.G, float), F0.shape) * F0 / x0,
                np.broadcast_to(np.asarray(self.B, float), F0.shape) * F0 / x0)


def scenario_stiffness(scenario, model, alpha, mode: str | None = None) -> MuscleStiffness | None:
    """The :class:`MuscleStiffness` of ``scenario`` at the optimum ``alpha`` for ``mode`` (one of
    :data:`STIFFNESS_MODES`; None: what the stability constraint counts at τ = 0 — ``reflex``
    when the reading ``stability_at_zero_delay`` is "Ji+Jd" (the thesis), else ``intrinsic``).
    ``reflex``: G = q_eff(α) + Gp, B = b + Gd (the linearised reflex at zero delay, docs/model.md §7);
    ``intrinsic``: G = q_eff(α), B = b (Bergmark's short-range stiffness and damping alone);
    ``none``: None (constant-tension actuators only)."""
    if mode is None:
        mode = "reflex" if scenario.readings.stability_at_zero_delay == "Ji+Jd" else "intrinsic"
    if mode not in STIFFNESS_MODES:
        raise SpineRefInputError(f"must be one of {', '.join(STIFFNESS_MODES)}, got {mode!r}",
                                 parameter="--stiffness")
    if mode == "none":
        return None
    q = scenario.stiffness_law.q_of(float(scenario.q), np.asarray(alpha, float))
    G, B = (q + scenario.Gp, scenario.b + scenario.Gd) if mode == "reflex" else (q, scenario.b)
    return MuscleStiffness(G, float(B), rest_lengths(model), mode)


def _expression(k: float, c: float) -> str:
    """Lepton expression of the tension k·s + c·ldot (s = stretch, ldot = lengthening speed), the
    coefficients at full precision (repr: round-trips exactly), no whitespace (OpenSim's rule)."""
    return f"{float(k)!r}*s+{float(c)!r}*ldot".replace("e+", "e")


def build_osim_model(model, alpha=None, *, name: str = "spine_ref_trunk",
                     stiffness: MuscleStiffness | None = None):
    """The ``opensim.Model`` of ``model`` (see the module docstring). ``alpha`` (90,) in [0, 1]:
    optional activations, added as a PrescribedController with constant controls. ``stiffness``
    (needs ``alpha``): one ``ExpressionBasedPathForce`` ``<muscle>_stiffness`` per muscle along its
    path, tension k·(l − x0) + c·l̇ (:class:`MuscleStiffness`)."""
    osim = import_opensim()

    p = model.params
    lam = np.asarray(p.lordosis_rad, float)
    om = osim.Model()
    om.setName(name)
    g = N_TO_GROUND @ np.array([0.0, 0.0, -float(p.g)])
    om.setGravity(osim.Vec3(*g))
    bodies = {}
    pelvis = osim.Body("pelvis", 1.0, osim.Vec3(0), osim.Inertia(1e-3, 1e-3, 1e-3))
    om.addBody(pelvis)
    bodies[6] = pelvis
    for b in (5, 4, 3, 2, 1, 0):
        Ib = p.inertia_body[b]
        body = osim.Body(BODY_NAMES[b], float(p.masses[b]), osim.Vec3(*map(float, p.com_body[b])),
                         osim.Inertia(float(Ib[0]), float(Ib[1]), float(Ib[2])))
        # display: the elliptic cylinder of docs/model.md §2 as an ellipsoid (la, lb, L/2) at the COM
        f = osim.PhysicalOffsetFrame(f"{BODY_NAMES[b]}_com", body,
                                     osim.Transform(osim.Vec3(*map(float, p.com_body[b]))))
        body.addComponent(f)
        f.attachGeometry(osim.Ellipsoid(float(p.la), float(p.lb), float(p.spacings[b]) / 2))
        om.addBody(body)
        bodies[b] = body
    weld = xyz_body_fixed(N_TO_GROUND @ _Rx(lam[6]))
    om.addJoint(osim.WeldJoint("ground_pelvis", om.getGround(), osim.Vec3(0), osim.Vec3(*weld),
                               pelvis, osim.Vec3(0), osim.Vec3(0)))
    spacing = {6: float(p.Lp), **{b: float(p.spacings[b]) for b in range(6)}}
    joints = {}
    for b in (5, 4, 3, 2, 1, 0):
        st = osim.SpatialTransform()
        for i, (cn, axis) in enumerate(zip(coordinate_names(b), np.eye(3))):
            ta = st.updTransformAxis(i)
            ta.setCoordinateNames(osim.ArrayStr(cn, 1))
            ta.setAxis(osim.Vec3(*axis))
            ta.set_function(osim.LinearFunction(1.0, 0.0))   # (setFunction segfaults, 4.6)
        j = osim.CustomJoint(joint_name(b), bodies[b + 1], osim.Vec3(0, 0, spacing[b + 1]),
                             osim.Vec3(float(lam[b] - lam[b + 1]), 0, 0), bodies[b],
                             osim.Vec3(0), osim.Vec3(0), st)
        om.addJoint(j)
        joints[b] = j
        for k in range(3):
            c = j.upd_coordinates(k)
            c.setDefaultValue(0.0)
            c.setDefaultSpeedValue(0.0)
            c.setRangeMin(-np.pi)
            c.setRangeMax(np.pi)
    a = None
    if alpha is not None:
        a = np.asarray(alpha, float).reshape(-1)
        if a.shape != (model.n_muscles,) or not np.all(np.isfinite(a)):
            raise SpineRefInputError(f"activations must be {model.n_muscles} finite values, got "
                                     f"shape {a.shape}", parameter="alpha")
    if stiffness is not None:
        if a is None:
            raise SpineRefInputError("the muscles' stiffness and damping need the optimal "
                                     "activations", parameter="stiffness")
        if not hasattr(osim, "ExpressionBasedPathForce"):
            raise SpineRefInputError(f"the muscles' stiffness and damping need OpenSim 4.6 "
                                     f"(ExpressionBasedPathForce); this is OpenSim "
                                     f"{osim.__version__} — use --stiffness none",
                                     parameter="--stiffness")
        kc = stiffness.coefficients(model.fmax_N, a)
    # Forces are appended to the ForceSet and the model finalised once below: Model.addForce
    # re-finalises the whole model on every call (O(n²): 1.3 s of CPU for the 187 forces of a
    # stiffness export, against 0.1 s this way); the written .osim is byte-identical.
    forces = om.updForceSet()
    acts = []
    for m, mname in enumerate(model.names):
        act = osim.PathActuator()
        act.setName(str(mname))
        act.set_optimal_force(float(model.fmax_N[m]))
        act.setMinControl(0.0)
        act.setMaxControl(1.0)
        points = _muscle_points(model, m)
        for k, (xyz, b) in enumerate(points):
            act.addNewPathPoint(f"{mname}_p{k}", bodies[b], osim.Vec3(*xyz))
        forces.adoptAndAppend(act)
        acts.append(act)
        if stiffness is None:
            continue
        spring = osim.ExpressionBasedPathForce()
        spring.setName(f"{mname}_stiffness")
        spring.setExpression(_expression(kc[0][m], kc[1][m]))
        spring.setRestingLength(float(stiffness.x0[m]))
        spring.setClampStretch(False)          # two-sided: s = l − x0 may be negative
        gp = spring.updGeometryPath()
        for k, (xyz, b) in enumerate(points):
            gp.appendNewPathPoint(f"{mname}_stiffness_p{k}", bodies[b], osim.Vec3(*xyz))
        forces.adoptAndAppend(spring)
    if int(p.IVD):
        for b in (5, 4, 3, 2, 1, 0):
            j = joints[b]
            forces.adoptAndAppend(osim.BushingForce(
                f"disc_{BODY_NAMES[b + 1]}_{BODY_NAMES[b]}", j.getParentFrame(), j.getChildFrame(),
                osim.Vec3(0), osim.Vec3(float(p.IKp), float(p.IKp), float(p.IKt)),
                osim.Vec3(0), osim.Vec3(float(p.IDp), float(p.IDp), float(p.IDt))))
    cables = []
    for lname, b, pt, F, in_ground in _load_forces(model):
        if in_ground is None:
            bt, ptt, mag = F
            cab = osim.PathActuator()
            cab.setName(f"load_{lname}")
            cab.set_optimal_force(float(mag) if mag > 0 else 1.0)
            cab.addNewPathPoint(f"load_{lname}_p0", bodies[b], osim.Vec3(*map(float, pt)))
            cab.addNewPathPoint(f"load_{lname}_p1", bodies[bt], osim.Vec3(*map(float, ptt)))
            forces.adoptAndAppend(cab)
            cables.append((cab, 1.0 if mag > 0 else 0.0))
            continue
        pf = osim.PrescribedForce(f"load_{lname}", bodies[b])
        pf.setForceFunctions(*(osim.Constant(float(v)) for v in F))
        pf.setPointFunctions(*(osim.Constant(float(v)) for v in pt))
        pf.setForceIsInGlobalFrame(bool(in_ground))
        pf.setPointIsInGlobalFrame(False)
        forces.adoptAndAppend(pf)
    om.finalizeFromProperties()
    if cables:
        lc = osim.PrescribedController()
        lc.setName("load_tension")
        for cab, u in cables:
            lc.addActuator(cab)
            lc.prescribeControlForActuator(cab.getName(), osim.Constant(u))
        om.addController(lc)
    if a is not None:
        pc = osim.PrescribedController()
        pc.setName("optimal_activations")
        for act, am in zip(acts, a):
            pc.addActuator(act)
            pc.prescribeControlForActuator(act.getName(), osim.Constant(float(am)))
        om.addController(pc)
    om.finalizeConnections()
    return om


@dataclass(frozen=True)
class ExportedFiles:
    """What :func:`export_osim` wrote: the model, and (with activations) the controls and the
    states files."""

    osim: Path
    controls: Path | None = None
    states: Path | None = None


def _check_destination(path) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".osim":
        raise SpineRefInputError(f"the output file must end in .osim, got {str(path)!r}",
                                 parameter="PATH")
    if path.exists() and path.is_dir():
        raise SpineRefInputError(f"{path} is a directory", parameter="PATH")
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise SpineRefInputError(f"{parent} is not a directory", parameter="PATH")
    return path


def export_osim(path, model, alpha=None, *, name: str = "spine_ref_trunk",
                stiffness: MuscleStiffness | None = None) -> ExportedFiles:
    """Write ``model`` (a Model) as an OpenSim model to ``path`` (``.osim``), atomically. With
    ``alpha`` (90,) also ``<stem>_controls.sto`` and ``<stem>_states.sto`` beside it; with
    ``stiffness`` the muscles' stiffness and damping elements (:func:`build_osim_model`)."""
    osim = import_opensim()

    path = _check_destination(path)
    om = build_osim_model(model, alpha, name=name, stiffness=stiffness)
    atomic_write(path, lambda tmp: om.printToXML(str(tmp)))
    if alpha is None:
        return ExportedFiles(path)
    a = np.asarray(alpha, float).reshape(-1)
    stem = path.with_suffix("")
    ctl, sts = Path(f"{stem}_controls.sto"), Path(f"{stem}_states.sto")

    def table(labels, row, table_name):
        t = osim.TimeSeriesTable()
        t.setColumnLabels(osim.StdVectorString(list(labels)))
        for time in (0.0, 1.0):
            t.appendRow(time, osim.RowVector(osim.StdVectorDouble([float(v) for v in row])))
        t.addTableMetaDataString("name", table_name)
        t.addTableMetaDataString("inDegrees", "no")
        return t

    ctl_table = table([str(n) for n in model.names], a, "optimal_activations")
    atomic_write(ctl, lambda tmp: osim.STOFileAdapter.write(ctl_table, str(tmp)))
    labels = []
    for b in range(6):
        for cn in coordinate_names(b):
            labels += [f"/jointset/{joint_name(b)}/{cn}/value", f"/jointset/{joint_name(b)}/{cn}/speed"]
    st_table = table(labels, np.zeros(len(labels)), "reference_posture")
    atomic_write(sts, lambda tmp: osim.STOFileAdapter.write(st_table, str(tmp)))
    return ExportedFiles(path, ctl, sts)


def export_scenario(path, scenario, *, optimise: bool = True, progress=lambda msg: None,
                    stiffness: str | None = None):
    """Export the Model of ``scenario`` (:func:`spine_ref.pipeline.spine_main.scenario_model`, its load
    included) and, with ``optimise``, its optimal activations (:func:`spine_ref.analysis.optimize.optimize`
    at the scenario's q, b, Gp, Gd, starts and seed) and the muscles' stiffness and damping at
    that optimum (``stiffness``: one of :data:`STIFFNESS_MODES`, None = what the stability
    constraint counts; :func:`scenario_stiffness`). Returns (ExportedFiles, OptimizationResult
    or None). The destination and the mode are checked before anything is computed."""
    _check_destination(path)
    if stiffness is not None and stiffness not in STIFFNESS_MODES:
        raise SpineRefInputError(f"must be one of {', '.join(STIFFNESS_MODES)}, got "
                                 f"{stiffness!r}", parameter="--stiffness")
    model = scenario_model(scenario)
    opt = None
    alpha = None
    if optimise:
        progress(f"{scenario.label}: optimising ({scenario.n_starts} starts)")
        problem, _ = build_problem(model, scenario)
        opt = optimize(problem, n_starts=scenario.n_starts, seed=scenario.seed,
                       margin=scenario.margin)
        if opt.success:
            alpha = opt.alpha
        else:
            progress(f"{scenario.label}: no optimum ({opt.status}); exporting without activations")
    ms = None if alpha is None else scenario_stiffness(scenario, model, alpha, stiffness)
    files = export_osim(path, model, alpha, name=f"spine_ref_{scenario.label}", stiffness=ms)
    return files, opt
