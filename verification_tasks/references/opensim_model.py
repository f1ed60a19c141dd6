"""Third-party engine for the whole chain (issue 11): the exported ``.osim``
(:mod:`spine_ref.studies.export_osim`) loaded back by OpenSim 4.6 and evaluated by OpenSim/Simbody —
muscle lengths, lengthening speeds and moment arms, the mass matrix, gravity, and the generalised
forces of muscles, discs and load — then mapped to the port's absolute angles.

What is the engine's and what is ours: the file is read by ``opensim.Model(path)``; every number
below comes from OpenSim (``GeometryPath``, ``SimbodyMatterSubsystem.calcM``,
``InverseDynamicsSolver``, ``computeMomentArm``). Ours is only the coordinate map θ → q_osim of
:func:`opensim_paths.joint_coordinates` (``turned=True``: the joints' parent frames are the discs'
dummy planes), built from the definition R_b = R1(λ_b + q1)·R2(q2)·R3(q3) without spine_ref's
kinematics, and its exact Jacobian T = ∂q_osim/∂θ (complex step, column i = the coordinate rates
along θ̇ = e_i). With u = T·θ̇ the kinetic energy, potential energy and virtual power are the same
functions in both sets of coordinates, so

    Mm = Tᵀ·M_osim·T,   Gm = Tᵀ·G_osim,   Q = Tᵀ·Q_osim,   moment arms −∂ML/∂θ = Tᵀ·r_osim,

and at θ̇ = 0 the accelerations map as θ̈ = T⁻¹·u̇.

Generalised forces from OpenSim: ``InverseDynamicsSolver.solve(s, u̇ = 0)`` returns
M·0 + C(q, u) − f_applied (all enabled forces and gravity); the force of one source is the
difference of two solves, all other forces disabled (``setAppliesForce``), with and without it —
gravity and C cancel. Gravity itself: with u = 0 (C = 0) and every force disabled the solve
returns −f_gravity = ∂PE/∂q = G_osim.

Process isolation: OpenSim and casadi cannot share a process. :func:`evaluate` runs the OpenSim
work in this process unless casadi is already imported, then in a fresh ``python`` subprocess
(inputs and outputs pickled through a temporary folder). A forward simulation (:data:`LONG_REQUESTS`)
is one long native call that a task's budget signal cannot interrupt (issue 30: a wrong damping
sign made one run for 7+ minutes past a 300 s budget), so under an armed task budget it runs in
the subprocess too, with hard limits of the budget left (:func:`registry.run_bounded`).
"""
from __future__ import annotations

import pickle
import sys
import tempfile
from pathlib import Path

import numpy as np

from spine_ref.physics.dynam import body_frames, dynam, mass_props
from spine_ref.physics.joint_loads import LEVELS, intervertebral_loads
from spine_ref.frames.rotate_anatomy import muscle_geometry
from spine_ref.studies.export_osim import export_osim
from spine_ref.physics.generalized_force import disc_Q, generalized_force, load_Q
from spine_ref.physics.ivd_calcs import ivd_calcs
from spine_ref.frames.kinematics import kinematics
from spine_ref.base.opensim_log import import_opensim
from spine_ref.analysis.optimize import optimize
from spine_ref.pipeline.spine_main import Scenario, build_problem, scenario_model
from spine_ref.physics.spineacc import state_derivative

from ..registry import armed_budget, check_bool, compare, run_bounded
from spine_ref.studies.export_osim import N_TO_GROUND
from .opensim_paths import EPS, TOL_ML, TOL_ML_REASON, TOL_MV, TOL_MV_REASON
from .opensim_runner import ExportedOsim, coordinate_jacobian, run_many

# ---------------------------------------------------------------------------------------------
#: requests that run one long native call (an integration): isolated under an armed budget
LONG_REQUESTS = frozenset({"simulate"})


def needs_isolation(jobs) -> bool:
    """Run ``jobs`` in a subprocess? When casadi is imported here (they cannot share a process),
    or when a task budget is armed and a job asks for a forward simulation: one long native call
    (Manager.integrate) that the budget's signal cannot interrupt, so it runs in a child with hard
    limits instead."""
    return "casadi" in sys.modules or (
        armed_budget() is not None
        and any(name in LONG_REQUESTS for _, _, req in jobs for name, _ in req))


def _exported_jobs(jobs, folder) -> list:
    """``jobs`` with every (model, alpha[, stiffness]) source exported into a folder of its own
    under ``folder``: (path, params, requests) only, as :func:`opensim_runner.run_many` takes."""
    out = []
    for k, (src, params, req) in enumerate(jobs):
        if not isinstance(src, (str, Path)):
            model, alpha, *stiffness = src
            src = exported(model, alpha, folder=Path(folder) / f"job{k}",
                           stiffness=(stiffness or [None])[0])
        out.append((str(src), params, req))
    return out


def evaluate_many(jobs, *, isolated: bool | None = None) -> list:
    """:func:`evaluate` of several jobs [(source, params, requests), …] — in one subprocess when
    isolated (one OpenSim start-up for all). The models are exported here; the subprocess imports
    only :mod:`.opensim_runner` (numpy and OpenSim, ≈ 1 s instead of the port's ≈ 3.5 s)."""
    if isolated is None:
        isolated = needs_isolation(jobs)
    root = Path(__file__).resolve().parents[2]
    with tempfile.TemporaryDirectory() as d:
        jobs = _exported_jobs(jobs, d)
        if not isolated:
            return run_many(jobs)
        inp, outp = Path(d) / "in.pkl", Path(d) / "out.pkl"
        inp.write_bytes(pickle.dumps(jobs))
        code = ("import pickle, sys; from verification_tasks.references.opensim_runner import "
                "run_many; a = pickle.load(open(sys.argv[1], 'rb')); "
                "pickle.dump(run_many(a), open(sys.argv[2], 'wb'))")
        pr = run_bounded([sys.executable, "-c", code, str(inp), str(outp)], cwd=root,
                         capture_output=True, text=True, what="OpenSim subprocess")
        if pr.returncode != 0:
            raise RuntimeError(f"OpenSim subprocess failed (exit {pr.returncode}):\n"
                               f"{pr.stderr[-3000:]}")
        outs = pickle.loads(outp.read_bytes())
        for o in outs:
            o["log"] = pr.stdout + pr.stderr   # OpenSim's own log (loading messages, warnings)
        return outs


def evaluate(source, params, requests, *, isolated: bool | None = None) -> dict:
    """Evaluate ``requests`` [(method name of :class:`ExportedOsim`, args), …] on the .osim at
    ``source`` (a path), or on the export of ``source`` = (Model, activations or None); returns
    {"names": muscle names in the file, "results": [...]} (+ "log" when isolated). In this
    process, unless casadi is imported here (then in a subprocess); ``isolated`` forces it."""
    return evaluate_many([(source, params, requests)], isolated=isolated)[0]


def exported(model, alpha=None, folder=None, stiffness=None) -> Path:
    """Export ``model`` (spine_ref.studies.export_osim.export_osim; ``stiffness`` a
    spine_ref.studies.export_osim.MuscleStiffness or None) into ``folder`` (default: a fresh temporary
    folder, removed when the process exits) and return the .osim path."""
    if folder is None:
        import atexit
        import shutil
        folder = tempfile.mkdtemp(prefix="spine_ref_osim_")
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return export_osim(Path(folder) / "model.osim", model, alpha, stiffness=stiffness).osim


__all__ = ["ExportedOsim", "evaluate", "exported", "coordinate_jacobian", "EPS"]


# ---- tolerances and the checks (groups 7, 9, 11) -----------------------------------------------
#: Round-off of a quantity mapped by T: each entry is a sum of ≤ 18 products with T (and, for Mm,
#: 18² products TᵀMT), each product one rounding; OpenSim's own evaluation (composite-body M,
#: inverse dynamics, the difference of two solves) adds a few roundings of the same magnitudes.
#: The bound k·eps·max(|T|ᵀ|X|(|T|)) with k = 64 covers 18 + 18 terms and OpenSim's ≲ 20 ulp.
K_ROUND = 64
K_ROUND_REASON = ("64·eps·max(|T|ᵀ|X_osim|(|T|)): ≤ 36 rounded products in the map by T = ∂q_osim/∂θ "
                  "plus OpenSim's own few roundings, on the summed magnitudes (not the result)")
#: Central-difference step for the disc stiffness at the reference posture, rad.
FD_H = 1e-5
#: Third-derivative bound of a disc's generalised force, N·m/rad³: the bushing's XYZ angles and
#: the port's swing–twist angles are compositions of ≤ 7 rotations (entries' derivatives ≤ 1 per
#: rad each, ≤ 7³ ≈ 343 terms in a third derivative) mapped by |T| ≤ 3, times the stiffness:
#: C ≤ 343·3·max(IKp, IKt) ≈ 1e3·K.
FD_C_PER_K = 1e3


def exported_osim(ctx):
    """The exported .osim of ctx.model (written once per context), or — when casadi is imported
    here and OpenSim must run in a subprocess — (ctx.model, None), exported there."""
    if "casadi" in sys.modules:
        return (ctx.model, None)
    return ctx.memo(("opensim_model", "path"), lambda: exported(ctx.model))


def opensim_checks_7_1_exported(ctx, out) -> list:
    """Task 7.1, third-party engine on the exported model: the port's ML, MV at ctx.stateo vs
    OpenSim's GeometryPath of the spine_ref.studies.export_osim file."""
    x = np.asarray(ctx.stateo, float)
    res = evaluate(exported_osim(ctx), ctx.params, [("lengths", (x[:18], x[18:]))])
    ML, MV = res["results"][0]
    idx = [res["names"].index(n) for n in ctx.model.names]
    return [compare("ML vs OpenSim 4.6 (exported .osim: joints on the discs' planes)", out["ML"],
                    ML[idx], TOL_ML, TOL_ML_REASON + "; one more fixed rotation per joint"),
            compare("MV vs OpenSim 4.6 getLengtheningSpeed (exported .osim)", out["MV"], MV[idx],
                    TOL_MV, TOL_MV_REASON)]


def opensim_checks_9_2_exported(ctx, out, states, port_tol) -> list:
    """Task 9.2, third-party engine on the exported model: the port's Mm, Gm at ``states``
    (k, 36) vs Tᵀ·M_osim·T (SimbodyMatterSubsystem.calcM) and Tᵀ·G_osim (inverse dynamics at rest,
    forces off). ``port_tol(ref)`` the group's own round-off tolerance, added."""
    X = np.asarray(states, float)
    req = [("mass_matrix", (x[:18],)) for x in X] + [("gravity", (x[:18],)) for x in X]
    r = evaluate(exported_osim(ctx), ctx.params, req)["results"]
    k = len(X)
    M = np.stack([a for a, _ in r[:k]])
    Ms = max(float(np.max(s)) for _, s in r[:k])
    G = np.stack([a for a, _ in r[k:]])
    Gs = max(float(np.max(s)) for _, s in r[k:])
    return [compare("Mm vs OpenSim calcM mapped Tᵀ·M·T (exported .osim)", out["Mm"], M,
                    K_ROUND * EPS * Ms + port_tol(M), K_ROUND_REASON + " + the group's 128·eps·max|Mm|"),
            compare("Gm vs OpenSim gravity (inverse dynamics at rest) mapped Tᵀ·G", out["Gm"], G,
                    K_ROUND * EPS * Gs + port_tol(G), K_ROUND_REASON + " + the group's 128·eps·max|Gm|")]


def _follower(model):
    from dataclasses import replace
    return replace(model, load_kinds=("follower",) * len(model.load_kinds))


def _disc_stiffness_port(model, h=FD_H):
    """The port's ∂Q_disc/∂θ at θ = 0 (18, 18) by central differences, step h."""
    def q(th):
        kin = kinematics(model.params, np.r_[th, np.zeros(18)])
        return disc_Q(model, kin, ivd_calcs(model.params, kin).moments)
    return np.column_stack([(q(h * e) - q(-h * e)) / (2 * h) for e in np.eye(18)])


def opensim_checks_11_1_exported(ctx, out, tensions) -> list:
    """Task 11.1, third-party engine on the exported model (OpenSim inverse dynamics of one force
    source at a time, mapped by Tᵀ):

    * muscles at ctx.stateo, tensions by actuation override, vs out["Q_muscle"]; and OpenSim's
      moment arms (computeMomentArm) · tensions vs out["Q_muscle"];
    * the dead load at ctx.stateo vs out["Q_load"]; the follower load (same points) vs the port's
      load_Q of the follower model;
    * discs at θ = 0 with θ̇ = stateo's rates (damping: both laws are −D·ω_r there) vs the port's;
      disc stiffness ∂Q/∂θ at θ = 0 by central differences, OpenSim vs the port (the bushing's XYZ
      angles and the port's swing–twist angles agree to first order; away from θ = 0 they differ
      at second order and are not compared);
    * the thesis scenario's optimum (normal_58.1, 200 N, q = 20, b = 2, Gp = 10, one seeded start):
      OpenSim's Q − Gm with the exported PrescribedController vs the port's, and OpenSim's θ̈ at
      rest vs the port's (equilibrium holds in OpenSim)."""
    x = np.asarray(ctx.stateo, float)
    th, thd = x[:18], x[18:]
    T = np.asarray(tensions, float)
    res = []
    names_ok = True
    # the exported model of ctx (dead load) and its follower twin
    r = evaluate(exported_osim(ctx), ctx.params,
                 [("Q", ("muscles", th, thd, T)), ("moment_arms", (th,)), ("Q", ("load", th, thd)),
                  ("Q", ("discs", np.zeros(18), thd))]
                 + [("Q", ("discs", s * FD_H * e)) for e in np.eye(18) for s in (1.0, -1.0)])
    rr = r["results"]
    names_ok = tuple(r["names"]) == tuple(ctx.model.names)
    res.append(check_bool("exported .osim: 90 PathActuators in the port's order", names_ok))
    (Qm, Qms), (MA, MAs), (Ql, Qls), (Qd0, Qd0s) = rr[:4]
    res.append(compare("Q muscles vs OpenSim inverse dynamics (exported .osim, tensions by override)",
                       out["Q_muscle"], Qm, K_ROUND * EPS * float(Qms.max()), K_ROUND_REASON))
    res.append(compare("Q muscles vs OpenSim moment arms (computeMomentArm) · tensions",
                       out["Q_muscle"], MA @ T, K_ROUND * EPS * float(MAs.max() * T.sum()),
                       "64·eps·max(|T|ᵀ|r|)·Σ tensions: 90 moment arms summed"))
    res.append(compare("Q dead load vs OpenSim PrescribedForce in ground (exported .osim)",
                       out["Q_load"], Ql, K_ROUND * EPS * float(Qls.max()), K_ROUND_REASON))
    kin0 = kinematics(ctx.params, np.r_[np.zeros(18), thd])
    Qd0_port = disc_Q(ctx.model, kin0, ivd_calcs(ctx.params, kin0).moments)
    res.append(compare("Q discs at θ = 0, θ̇ = stateo's vs OpenSim BushingForce (damping)",
                       Qd0_port, Qd0, K_ROUND * EPS * float(Qd0s.max()), K_ROUND_REASON))
    fd = np.column_stack([(rr[4 + 2 * i][0] - rr[5 + 2 * i][0]) / (2 * FD_H) for i in range(18)])
    fd_s = max(float(rr[4 + j][1].max()) for j in range(36))
    Kmax = max(ctx.params.IKp, ctx.params.IKt)
    tol_k = 2 * (FD_H ** 2 / 6 * FD_C_PER_K * Kmax) + 2 * K_ROUND * EPS * fd_s / FD_H
    res.append(compare("disc stiffness ∂Q/∂θ at θ = 0: OpenSim bushings vs the port (central "
                       "differences, h = 1e-5 rad)", _disc_stiffness_port(ctx.model), fd, tol_k,
                       "both central differences: 2·(h²/6·C + 64·eps·scale/h), C = 1e3·max(IKp, "
                       "IKt) the third-derivative bound (≤ 7 rotations, |T| ≤ 3)"))
    # follower load
    fm = _follower(ctx.model)
    rf = evaluate((fm, None), ctx.params, [("Q", ("load", th, thd))])["results"][0]
    res.append(compare("Q follower load vs OpenSim PrescribedForce in the body's axes",
                       load_Q(fm, kinematics(ctx.params, x)), rf[0],
                       K_ROUND * EPS * float(rf[1].max()), K_ROUND_REASON))

    # the optimum of the thesis scenario: equilibrium in OpenSim
    sc, m, opt = ctx.memo(("opensim_model", "optimum"), _thesis_optimum)
    if not opt.success:
        res.append(check_bool("thesis scenario optimum found for the OpenSim equilibrium check",
                              False, opt.reason))
        return res
    ro = evaluate((m, opt.alpha), m.params, [("equilibrium_residual", (np.zeros(18),)),
                                             ("accelerations", (np.zeros(18),)),
                                             ("joint_reactions", (np.zeros(18),))])["results"]
    (req, reqs), acc, reactions = ro
    kin = kinematics(m.params, np.zeros(36))
    d = dynam(m.params, kin)
    r_port = generalized_force(m, kin, muscle_tension=m.fmax_N * opt.alpha,
                               disc_moments=ivd_calcs(m.params, kin).moments) - d.Gm
    tol_r = K_ROUND * EPS * float(reqs.max())
    res.append(compare("scenario optimum: Q − Gm at rest, OpenSim (PrescribedController of the "
                       "optimal activations) vs the port", r_port, req, tol_r, K_ROUND_REASON))
    qdd = state_derivative(m, np.zeros(36), opt.alpha, sc.q, sc.b)[18:]
    tol_a = float(np.linalg.norm(np.linalg.inv(d.Mm), 2)) * tol_r * np.sqrt(18)
    res.append(compare("scenario optimum: θ̈ at rest, OpenSim (T⁻¹·u̇) vs the port", qdd, acc,
                       tol_a, "‖Mm⁻¹‖₂·√18·(the Q − Gm tolerance): the solve amplifies the residual's "
                       "round-off by at most ‖Mm⁻¹‖",
                       detail=f"max |θ̈| in OpenSim = {np.abs(acc).max():.3g} rad/s² (the "
                              f"optimiser's equilibrium residual {opt.equilibrium_residual:.3g})"))
    # issue 26: the intervertebral loads vs OpenSim's JointReaction analysis (same subprocess)
    return res + opensim_checks_joint_reaction(ctx, reactions)


#: Round-off of a reaction: each engine sums the forces crossing a level — the ≤ n_F segment
#: forces, weights, load and inertial forces (n_F = 160 terms at most: 148 segments + 6 weights
#: + 6 inertial forces) — with γ_n ≤ n·eps relative to the sum of their magnitudes (recursive
#: summation), each term itself from a unit vector and a tension (≤ 8 roundings); OpenSim's
#: recursion adds one shift and rotation per body (≤ 6 × 9 products, covered by the 8). Both
#: engines: 2·(n_F + 8)·eps·Σ|terms|, moments with the levers of the terms (Σ|r × f|).
JR_TERMS = 160
JR_REASON = ("2·(160 + 8)·eps·Σ|terms| of the level (both engines sum ≤ 160 forces — segments, "
             "weights, load, inertia — each from ≤ 8 roundings); moments with Σ|r × f|")


def joint_reaction_scales(model, alpha):
    """Σ|terms| per level of the force and of the moment about the joint (6,), (6,): the magnitudes
    of every crossing segment force, weight and load (the quantities that cancel into the
    reaction; the inertial forces at the optimum's θ̈ ≈ 1e−5 rad/s² are below 1e−4 N), from the
    port's geometry at the reference posture; the levers of the weights and the load are bounded
    by 1 m (the trunk's bodies and the load point lie within 0.7 m of every joint)."""
    fr = body_frames(model.params, np.zeros(18), np.zeros(18))
    geo = muscle_geometry(model, fr)
    T = model.fmax_N * np.asarray(alpha, float)
    bodies = np.asarray(model.path_bodies)
    ba, bb = bodies[model.seg_a], bodies[model.seg_b]
    f = np.abs(T[model.seg_muscle])
    pa = geo.pa.T
    m, g = mass_props(model.params)[0], model.params.g
    sF, sM = np.zeros(6), np.zeros(6)
    for d in range(6):
        cross_d = (np.minimum(ba, bb) <= d) & (np.maximum(ba, bb) > d)
        lever = np.linalg.norm(pa[cross_d] - fr.O[d], axis=-1)
        w = m[: d + 1] * g
        sF[d] = f[cross_d].sum() + w.sum() + float(np.sum(model.load_magnitudes_N))
        sM[d] = (f[cross_d] * lever).sum() + (w.sum() + float(np.sum(model.load_magnitudes_N))) * 1.0
    return sF, sM


def opensim_checks_joint_reaction(ctx, reactions=None) -> list:
    """Issue 26: the port's intervertebral loads (spine_ref.physics.joint_loads) at the thesis
    scenario's optimum vs OpenSim's own JointReaction analysis on the exported model with the
    optimum's activations (PrescribedController: tension fmax·α, the port's tensions at x̄).
    ``reactions``: :meth:`ExportedOsim.joint_reactions` already evaluated (task 11.1 asks for it
    in the subprocess of its equilibrium checks); None evaluates it here."""
    sc, m, opt = ctx.memo(("opensim_model", "optimum"), _thesis_optimum)
    if not opt.success:
        return [check_bool("thesis scenario optimum found for the JointReaction check", False,
                           opt.reason)]
    if reactions is None:
        reactions = evaluate((m, opt.alpha), m.params,
                             [("joint_reactions", (np.zeros(18),))])["results"][0]
    F, M, p = reactions
    jl = intervertebral_loads(m, np.zeros(36), opt.alpha, sc.q, sc.b)
    A = N_TO_GROUND
    sF, sM = joint_reaction_scales(m, opt.alpha)
    k = 2 * (JR_TERMS + 8) * EPS
    names = ", ".join(LEVELS)
    return [
        compare(f"intervertebral force at every level ({names}) vs OpenSim's JointReaction "
                "(parent on child, in ground)", (A @ jl.force[..., None])[..., 0], F,
                k * float(sF.max()), JR_REASON,
                detail=f"largest |F| = {np.abs(F).max():.4g} N; Σ|terms| ≤ {sF.max():.4g} N"),
        compare("moment a spherical joint carries (port: Newton–Euler residual beside the disc's "
                "moment) vs OpenSim's JointReaction moment", (A @ jl.joint_moment[..., None])[..., 0],
                M, k * float(sM.max()), JR_REASON),
        compare("point of the reaction (the joint centre O_d) vs OpenSim's", (A @ jl.origin[..., None])[..., 0],
                p, 64 * EPS * 1.0, "64·eps·1 m: the origins are chained sums of ≤ 6 rotated spacings "
                "(< 1 m) in both engines"),
    ]


def _thesis_optimum():
    """(Scenario, Model, one-start optimum) of the thesis scenario (normal lordosis, 200 N)."""
    sc = Scenario(n_starts=1)
    m = scenario_model(sc)
    problem, _ = build_problem(m, sc)
    return sc, m, optimize(problem, n_starts=sc.n_starts, seed=sc.seed, margin=sc.margin)


def forward_drift(times=(0.5, 1.0, 2.0)):
    """[(t, max |q_osim|)]: OpenSim forward simulation (Manager, accuracy 1e-8) of the exported
    thesis scenario (normal lordosis, 200 N, one-start optimum as PrescribedController) from the
    reference posture — in equilibrium, but without the muscles' short-range stiffness."""
    osim = import_opensim()

    sc = Scenario(n_starts=1)
    m = scenario_model(sc)
    problem, _ = build_problem(m, sc)
    opt = optimize(problem, n_starts=1, seed=sc.seed, margin=sc.margin)
    with tempfile.TemporaryDirectory() as d:
        model = osim.Model(str(exported(m, opt.alpha, folder=d)))
        s = model.initSystem()
        mgr = osim.Manager(model)
        mgr.setIntegratorAccuracy(1e-8)
        s.setTime(0.0)
        mgr.initialize(s)
        out = []
        for t in times:
            s = mgr.integrate(t)
            out.append((t, max(abs(s.getQ().get(i)) for i in range(s.getNQ()))))
    return out

