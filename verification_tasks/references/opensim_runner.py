"""The OpenSim side of the third-party checks, light enough for a child interpreter: an exported
.osim loaded by OpenSim with the port's state map (:class:`ExportedOsim`), the joint coordinates
of the exported model (independent rotations, complex-step rates) and :func:`run_many`, which
evaluates requests on .osim files. It imports numpy and OpenSim only — not spine_ref's model,
optimiser or pipeline — so the subprocess that runs OpenSim under a task's budget
(verification_tasks/references/opensim_model.evaluate_many) starts in about a second instead of
the ≈ 3.5 s of importing the whole port; the models are exported by the caller.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from spine_ref.base.opensim_log import import_opensim

EPS = np.finfo(float).eps
BODY_NAMES = {0: "body0", 1: "L1", 2: "L2", 3: "L3", 4: "L4", 5: "L5", 6: "pelvis"}
_CS_H = 1e-30


# ---- rotations (complex-capable, for the complex-step rates) --------------------------------
def _R1(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.array([[o, z, z], [z, c, -s], [z, s, c]])


def _R2(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.array([[c, z, s], [z, o, z], [-s, z, c]])


def _R3(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.array([[c, -s, z], [s, c, z], [z, z, o]])


def absolute_rotations(params, theta):
    """[R_0 … R_5, R_6] from the definition R_b = R1(λ_b + q1)·R2(q2)·R3(q3), R_6 = R1(λ_6)."""
    lam = np.asarray(params.lordosis_rad, dtype=float)
    th = np.asarray(theta).reshape(6, 3)
    Rs = [_R1(lam[b] + th[b, 0]) @ _R2(th[b, 1]) @ _R3(th[b, 2]) for b in range(6)]
    Rs.append(_R1(lam[6] + 0 * th[0, 0]))
    return Rs


def xyz_angles(R):
    """(a, b, c) with R = R1(a)·R2(b)·R3(c), |b| < π/2."""
    a = np.arctan2(-R[1, 2], R[2, 2])
    b = np.arctan2(R[0, 2], np.hypot(R[1, 2], R[2, 2]))
    c = np.arctan2(-R[0, 1], R[0, 0])
    if abs(R[0, 2]) > 1 - 1e-6:  # |b| within ~1.4e-3 rad of π/2: a, c not separable
        raise ValueError(f"joint rotation near gimbal lock of the X-Y-Z joint (b = {b:.6f} rad)")
    return np.array([a, b, c])


def joint_coordinates(params, theta, thetad=None, *, turned: bool = False):
    """Joint X-Y-Z angles (6, 3) for bodies 0..5 relative to the body below, and their rates
    (6, 3) if ``thetad`` is given (exact: complex-step Ṙ, see the module docstring).

    ``turned``: the joint's parent frame is the body below turned about its axis 1 by
    λ_b − λ_{b+1} (the disc's dummy plane, as in the exported .osim of spine_ref.studies.export_osim), so
    the relative rotation is R1(λ_b − λ_{b+1})ᵀ·R_{b+1}ᵀ·R_b (all angles 0 at θ = 0)."""
    theta = np.asarray(theta, dtype=float)
    lam = np.asarray(params.lordosis_rad, dtype=float)
    turn = [_R1(lam[b] - lam[b + 1]) if turned else np.eye(3) for b in range(6)]
    Rs = absolute_rotations(params, theta)
    q = np.zeros((6, 3))
    for b in range(6):
        q[b] = xyz_angles(turn[b].T @ Rs[b + 1].T @ Rs[b])
    if thetad is None:
        return q, None
    Rc = absolute_rotations(params, theta + 1j * _CS_H * np.asarray(thetad, dtype=float))
    qd = np.zeros((6, 3))
    for b in range(6):
        Rrel_c = turn[b].T @ Rc[b + 1].T @ Rc[b]    # plain transpose: analytic in the step
        Rrel, Rrel_dot = Rrel_c.real, Rrel_c.imag / _CS_H
        W = Rrel.T @ Rrel_dot
        w = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
        _, bb, cc = q[b]
        Rz, Ry = _R3(cc), _R2(bb)
        E = np.column_stack([Rz.T @ Ry.T @ [1.0, 0, 0], Rz.T @ [0, 1.0, 0], [0, 0, 1.0]])
        qd[b] = np.linalg.solve(E, w)
    return q, qd


_AXES = "xyz"


def coordinate_jacobian(params, theta) -> np.ndarray:
    """T (18, 18) = ∂q_osim/∂θ, rows in the order body 0 (x, y, z), body 1, … (exact: each column
    is the complex-step coordinate rate along θ̇ = e_i)."""
    T = np.zeros((18, 18))
    for i in range(18):
        e = np.zeros(18)
        e[i] = 1.0
        T[:, i] = joint_coordinates(params, theta, e, turned=True)[1].reshape(18)
    return T


class ExportedOsim:
    """An exported .osim loaded by OpenSim, with the port's state map. Coordinates are held in
    the order body 0 (x, y, z) … body 5; ``mob`` maps them to Simbody's mobility indices."""

    def __init__(self, path, params):
        osim = import_opensim()

        self.osim = osim
        self.params = params
        self.model = osim.Model(str(path))
        self.state = self.model.initSystem()
        cs = self.model.getCoordinateSet()
        self.coords = [cs.get(f"{BODY_NAMES[b]}_{a}") for b in range(6) for a in _AXES]
        fs = self.model.getForceSet()
        self.forces = [fs.get(i) for i in range(fs.getSize())]
        # the loads are the forces named load_* (PrescribedForce, or a PathActuator cable)
        self.loads = [f for f in self.forces if f.getName().startswith("load_")]
        self.actuators = [osim.PathActuator.safeDownCast(f) for f in self.forces
                          if f.getConcreteClassName() == "PathActuator"
                          and not f.getName().startswith("load_")]
        self.names = tuple(a.getName() for a in self.actuators)
        self.discs = [f for f in self.forces if f.getConcreteClassName() == "BushingForce"]
        # the muscles' stiffness and damping elements (<muscle>_stiffness), if exported
        self.springs = [f for f in self.forces
                        if f.getConcreteClassName() == "ExpressionBasedPathForce"]
        s = self.state
        for c in self.coords:
            c.setSpeedValue(s, 0.0)
        self.mob = np.zeros(18, int)
        for k, c in enumerate(self.coords):
            c.setSpeedValue(s, 1.0)
            u = np.array([s.getU().get(i) for i in range(s.getNU())])
            self.mob[k] = int(np.flatnonzero(u == 1.0)[0])
            c.setSpeedValue(s, 0.0)
        self.qmob = np.zeros(18, int)
        q_ref = np.array([s.getQ().get(i) for i in range(s.getNQ())])
        for k, c in enumerate(self.coords):
            v = c.getValue(s)
            c.setValue(s, v + 0.5, False)
            q = np.array([s.getQ().get(i) for i in range(s.getNQ())])
            self.qmob[k] = int(np.flatnonzero(q != q_ref)[0])
            c.setValue(s, v, False)
        self.ids = osim.InverseDynamicsSolver(self.model)
        self._T = {}                                   # T(θ) per posture (θ.tobytes())

    # ---- state ------------------------------------------------------------------------------
    def set_state(self, theta, thetad=None):
        """Coordinates and speeds of the port's θ (18,), θ̇ (18,) (None: at rest); realises
        Velocity. Returns T (18, 18)."""
        theta = np.asarray(theta, float)
        q, qd = joint_coordinates(self.params, theta, np.zeros(18) if thetad is None else thetad,
                                  turned=True)
        s = self.state
        for c, v, w in zip(self.coords, q.reshape(18), qd.reshape(18)):
            c.setValue(s, float(v), False)
            c.setSpeedValue(s, float(w))
        self.model.realizeVelocity(s)
        key = theta.tobytes()
        if key not in self._T:
            self._T[key] = coordinate_jacobian(self.params, theta)
        return self._T[key]

    def _apply_only(self, keep):
        names = {f.getName() for f in keep}       # (SWIG proxies of one object are not ==)
        for f in self.forces:
            f.setAppliesForce(self.state, f.getName() in names)

    def _inverse_dynamics(self) -> np.ndarray:
        osim = self.osim
        r = self.ids.solve(self.state, osim.Vector(self.state.getNU(), 0.0))
        return np.array([r.get(int(i)) for i in self.mob])

    def generalized_force(self, keep):
        """Q_osim (18,) of the forces ``keep`` (OpenSim Force objects) at the current state, in
        coordinate order, and its round-off scale |ID without| + |ID with| (18,)."""
        self._apply_only([])
        base = self._inverse_dynamics()
        self._apply_only(keep)
        with_f = self._inverse_dynamics()
        self._apply_only(self.forces)
        return base - with_f, np.abs(base) + np.abs(with_f)

    def body_properties(self):
        """{body b: (mass kg, COM (3,) m in body axes, inertia (6,) kg·m² about the COM:
        xx, yy, zz, xy, xz, yz)} as OpenSim holds them."""
        out = {}
        bs = self.model.getBodySet()
        for b in range(7):
            body = bs.get(BODY_NAMES[b])
            c, I = body.getMassCenter(), body.getInertia()
            m, p = I.getMoments(), I.getProducts()
            out[b] = (body.getMass(), np.array([c.get(i) for i in range(3)]),
                      np.array([m.get(i) for i in range(3)] + [p.get(i) for i in range(3)]))
        return out

    # ---- quantities in the port's coordinates -----------------------------------------------
    def lengths(self, theta, thetad):
        self.set_state(theta, thetad)
        s = self.state
        return (np.array([a.getLength(s) for a in self.actuators]),
                np.array([a.getLengtheningSpeed(s) for a in self.actuators]))

    def moment_arms(self, theta):
        """(18, 90) −∂ML/∂θ from OpenSim's ``computeMomentArm`` (r = −∂L/∂q_osim) mapped by Tᵀ,
        and its round-off scale |T|ᵀ|r|."""
        T = self.set_state(theta)
        s = self.state
        r = np.array([[a.computeMomentArm(s, c) for a in self.actuators] for c in self.coords])
        return T.T @ r, np.abs(T).T @ np.abs(r)

    def mass_matrix(self, theta):
        """Mm (18, 18) = Tᵀ·M_osim·T and its round-off scale |T|ᵀ|M_osim||T|."""
        osim = self.osim
        T = self.set_state(theta)
        M = osim.Matrix()
        self.model.getMatterSubsystem().calcM(self.state, M)
        Mo = np.array([[M.get(int(i), int(j)) for j in self.mob] for i in self.mob])
        return T.T @ Mo @ T, np.abs(T).T @ np.abs(Mo) @ np.abs(T)

    def gravity(self, theta):
        """Gm (18,) = Tᵀ·G_osim and its round-off scale |T|ᵀ|G_osim|."""
        T = self.set_state(theta)
        self._apply_only([])
        G = self._inverse_dynamics()
        self._apply_only(self.forces)
        return T.T @ G, np.abs(T).T @ np.abs(G)

    def _cancelling_magnitudes(self):
        """|G_osim| + Σ_sources |Q_source,osim| (18,) at the current state, OpenSim's coordinates:
        the magnitudes that cancel at equilibrium (round-off scale of the residual)."""
        self._apply_only([])
        G = self._inverse_dynamics()
        scale = np.abs(G)
        for group in (self.actuators, self.springs, self.discs, self.loads):
            self._apply_only(group)
            scale = scale + np.abs(G - self._inverse_dynamics())
        self._apply_only(self.forces)
        return scale

    def equilibrium_residual(self, theta):
        """Q − Gm (18,) at rest at θ with every force and the model's controls (= −Tᵀ·ID with
        u̇ = 0; the port's Mm·θ̈), and its round-off scale |T|ᵀ(|G_osim| + Σ_sources |Q_source|)
        (the magnitudes that cancel at equilibrium, not the residual)."""
        T = self.set_state(theta)
        scale = self._cancelling_magnitudes()
        r = self._inverse_dynamics()
        return -T.T @ r, np.abs(T).T @ scale

    def Q(self, source, theta, thetad=None, tension=None):
        """Q (18,) of "muscles" (tensions (90,) N by actuation override, or the model's
        controller if ``tension`` is None), "discs", "load" or "all" (every force) at θ, θ̇, and
        its round-off scale |T|ᵀ·(|ID without| + |ID with|) (18,)."""
        T = self.set_state(theta, thetad)
        keep = {"muscles": self.actuators, "discs": self.discs, "load": self.loads,
                "all": self.forces}[source]
        if tension is not None:
            for a, t in zip(self.actuators, np.asarray(tension, float)):
                a.overrideActuation(self.state, True)
                a.setOverrideActuation(self.state, float(t))
        try:
            Q, scale = self.generalized_force(list(keep))
            return T.T @ Q, np.abs(T).T @ scale
        finally:
            if tension is not None:
                for a in self.actuators:
                    a.overrideActuation(self.state, False)

    def spring_tensions(self, theta, thetad):
        """The muscles' stiffness and damping elements at θ, θ̇: (names, tension (n,) N, length
        (n,) m, lengthening speed (n,) m/s, resting length (n,) m), as OpenSim evaluates them."""
        self.set_state(theta, thetad)
        s = self.state
        self.model.realizeDynamics(s)                 # the tension is a Dynamics-stage cache
        sp = [self.osim.ExpressionBasedPathForce.safeDownCast(f) for f in self.springs]
        return (tuple(f.getName() for f in sp), np.array([f.getTension(s) for f in sp]),
                np.array([f.getLength(s) for f in sp]),
                np.array([f.getLengtheningSpeed(s) for f in sp]),
                np.array([f.getRestingLength() for f in sp]))

    def state_derivative_osim(self, q, u) -> np.ndarray:
        """OpenSim's state derivative (q̇, u̇) (36,) at coordinates q (18,) and speeds u (18,)
        (coordinate order), every force and the model's controls: realizeAcceleration."""
        s = self.state
        for c, v, w in zip(self.coords, q, u):
            c.setValue(s, float(v), False)
            c.setSpeedValue(s, float(w))
        self.model.realizeAcceleration(s)
        qd, ud = s.getQDot(), s.getUDot()
        return np.array([qd.get(int(i)) for i in self.qmob] + [ud.get(int(i)) for i in self.mob])

    def linearisation(self, h, theta=None, estimate=True):
        """OpenSim's linearisation about the posture ``theta`` (default the reference θ = 0) at
        rest, in the port's coordinates: J = S⁻¹·J_osim·S with S = ∂(q, u)/∂(θ, θ̇) =
        blockdiag(T, T) at θ̇ = 0 (T = ∂q_osim/∂θ), J_osim by central differences of
        :meth:`state_derivative_osim` with step ``h`` on every coordinate and speed. Returns
        (J(h) (36, 36), J(2h) (36, 36), scale) — J(2h) for the truncation estimate (None without
        ``estimate``), ``scale`` the magnitude of the cancelling terms of u̇
        (|M_osim⁻¹|·(|G| + Σ_sources |Q|), 18,) for the round-off estimate, in OpenSim's
        coordinates."""
        theta = np.zeros(18) if theta is None else np.asarray(theta, float)
        T = self.set_state(theta)
        q0 = np.array([c.getValue(self.state) for c in self.coords])
        M = self.osim.Matrix()
        self.model.getMatterSubsystem().calcM(self.state, M)
        Mo = np.array([[M.get(int(i), int(j)) for j in self.mob] for i in self.mob])
        f_scale = np.abs(np.linalg.inv(Mo)) @ self._cancelling_magnitudes()
        x0 = np.r_[q0, np.zeros(18)]

        def jac(step):
            cols = []
            for k in range(36):
                e = np.zeros(36)
                e[k] = step
                fp = self.state_derivative_osim((x0 + e)[:18], (x0 + e)[18:])
                fm = self.state_derivative_osim((x0 - e)[:18], (x0 - e)[18:])
                cols.append((fp - fm) / (2 * step))
            return np.column_stack(cols)
        S = np.zeros((36, 36))
        S[:18, :18] = T
        S[18:, 18:] = T
        Jh, J2h = (np.linalg.solve(S, jac(st) @ S) if st else None
                   for st in (h, 2 * h if estimate else None))
        self.set_state(theta)
        return Jh, J2h, f_scale

    def simulate(self, perturbation, times, accuracy=1e-5, stop_above=None):
        """Forward simulation (``osim.Manager``, CPodes — implicit BDF: the trunk's spectrum reaches
        ≈ 3e4 1/s, which makes explicit integrators take ~1e5 steps — at ``accuracy``) from rest
        at the reference posture with the coordinates ``perturbation`` {name: rad} set. Returns
        q (k, 18) and u (k, 18), coordinate order, at the first k of ``times`` (s): all of them,
        or — with ``stop_above`` (rad) — up to and including the first output time at which some
        |q| exceeds it (a falling trunk is not integrated further)."""
        osim = self.osim
        s = self.model.initSystem()
        cs = self.model.getCoordinateSet()
        for name, v in perturbation.items():
            cs.get(name).setValue(s, float(v))
        mgr = osim.Manager(self.model)
        mgr.setIntegratorMethod(osim.Manager.IntegratorMethod_CPodes)
        mgr.setIntegratorAccuracy(float(accuracy))
        s.setTime(0.0)
        mgr.initialize(s)
        Q, U = [], []
        for t in times:
            s = mgr.integrate(float(t))
            Q.append([c.getValue(s) for c in self.coords])
            U.append([c.getSpeedValue(s) for c in self.coords])
            if stop_above is not None and max(abs(v) for v in Q[-1]) > stop_above:
                break
        self.state = self.model.initSystem()
        return np.array(Q), np.array(U)

    def joint_reactions(self, theta):
        """OpenSim's JointReaction analysis at rest at θ with every force and the model's controls:
        per joint of body b = 0 … 5 (the joint to the body below), the force and moment the parent
        (body b + 1) exerts on the child (body b) at the child frame's origin, in ground, and that
        point: (F (6, 3) N, M (6, 3) N·m, p (6, 3) m), ground axes (x anterior, y up, z right),
        read back from the analysis's .sto written at 20 significant digits."""
        osim = self.osim
        jr = osim.JointReaction()
        jr.setName("jra")
        jr.setModel(self.model)
        jr.setInDegrees(False)
        names, on, frame = osim.ArrayStr(), osim.ArrayStr(), osim.ArrayStr()
        for b in range(6):
            names.append(f"{BODY_NAMES[b + 1]}_{BODY_NAMES[b]}")
        on.append("child")
        frame.append("ground")
        jr.setJointNames(names)
        jr.setOnBody(on)
        jr.setInFrame(frame)
        self.model.addAnalysis(jr)
        self.state = self.model.initSystem()
        self._T.clear()
        self.set_state(theta)
        self.model.realizeAcceleration(self.state)
        precision, scientific = osim.IO.GetPrecision(), osim.IO.GetScientific()
        try:
            osim.IO.SetPrecision(20)
            osim.IO.SetScientific(True)
            jr.begin(self.state)
            jr.step(self.state, 0)
            jr.end(self.state)
            with tempfile.TemporaryDirectory() as d:
                jr.printResults("jr", d, -1, ".sto")
                (f,) = list(Path(d).iterdir())
                text = f.read_text()
        finally:
            osim.IO.SetPrecision(precision)
            osim.IO.SetScientific(scientific)
        lines = text.split("endheader", 1)[1].strip().splitlines()
        labels = lines[0].split("\t")[1:]
        vals = np.array([float(v) for v in lines[1].split("\t")[1:]])
        out = np.zeros((6, 9))
        for b in range(6):
            pre = f"{BODY_NAMES[b + 1]}_{BODY_NAMES[b]}_on_{BODY_NAMES[b]}_in_ground_"
            out[b] = [vals[labels.index(pre + k)] for k in
                      ("fx", "fy", "fz", "mx", "my", "mz", "px", "py", "pz")]
        return out[:, :3], out[:, 3:6], out[:, 6:]

    def accelerations(self, theta) -> np.ndarray:
        """θ̈ (18,) at rest at θ with every force enabled: T⁻¹·u̇ (u̇ from realizeAcceleration)."""
        T = self.set_state(theta)
        self.model.realizeAcceleration(self.state)
        ud = self.state.getUDot()
        return np.linalg.solve(T, np.array([ud.get(int(i)) for i in self.mob]))


def run(path, params, requests) -> dict:
    """Evaluate ``requests`` [(method name of :class:`ExportedOsim`, args), …] on the .osim at
    ``path``: {"names": muscle names in the file, "results": [...]}."""
    om = ExportedOsim(path, params)
    return {"names": om.names, "results": [getattr(om, name)(*args) for name, args in requests]}


def run_many(jobs) -> list:
    """:func:`run` of each job (path, params, requests), in order."""
    return [run(*job) for job in jobs]
