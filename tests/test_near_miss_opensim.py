"""Near misses of the OpenSim reference tolerances (verification_tasks/references/opensim_paths.py
and opensim_model.py — the checks of tasks 7.1, 9.2 and 11.1 that docs/opensim.md's agreement
figures (verification_tasks/opensim_agreement.py) list): for each comparison, an engine answer
off by 2× the tolerance — written out here from the derivation stated next to it — fails that
check and one off by 0.5× passes, every other check passing, so a tolerance loosened tenfold goes
red.

OpenSim itself is not run: the engine (``evaluate``, ``_cached``) is replaced by a stand-in that
returns the port's own values (or given arrays) with the named entry moved; the checks' arithmetic
— which value is compared with which, and the tolerance — is what is under test. The agreement of
the real engine with the port is tests/test_export_osim.py's and the tasks'.
"""
from __future__ import annotations

import types

import numpy as np
import pytest

from spine_ref.frames.kinematics import kinematics
from spine_ref.physics.dynam import dynam
from spine_ref.physics.generalized_force import disc_Q, generalized_force, load_Q
from spine_ref.physics.ivd_calcs import ivd_calcs
from spine_ref.physics.joint_loads import intervertebral_loads
from spine_ref.physics.spineacc import state_derivative
from spine_ref.pipeline.spine_main import Scenario
from spine_ref.studies.export_osim import N_TO_GROUND
from verification_tasks.references import opensim_model as om
from verification_tasks.references import opensim_paths as op
from verification_tasks.registry import Context

EPS = np.finfo(float).eps
K = 64                   # ≤ 36 rounded products in the map by T plus OpenSim's few roundings
TOL_ML = 500 * EPS       # ≤ 7 segments × 2 end points × ≲ 30 ulp of 1 m
TOL_MV = 3000 * EPS      # the length budget × |ω| ≲ 3 rad/s × cond(Euler-rate matrix) ≲ 2
H = 1e-5                 # the disc-stiffness central-difference step, rad
C_PER_K = 1e3            # third-derivative bound per unit stiffness: 343 terms × |T| ≤ 3
JR_K = 2 * (160 + 8) * EPS   # both engines sum ≤ 160 forces, each from ≤ 8 roundings
TIMES = [(0.5, True), (2.0, False)]


def _names(n=90):
    return tuple(f"m{i}" for i in range(n))


# ---------------------------------------------------------------------------------- 7.1
@pytest.mark.parametrize("route", ["paths", "exported"])
@pytest.mark.parametrize("key", ["ML", "MV"])
@pytest.mark.parametrize("times, ok", TIMES)
def test_7_1_opensim_length_and_speed_tolerances_at_their_edge(monkeypatch, route, key, times,
                                                               ok):
    """ML 500 eps, MV 3000 eps — OpenSim's GeometryPath (7.1's own model, opensim_paths) and the
    exported .osim (opensim_model): the engine's answer = the candidate's with one muscle moved
    by times × the tolerance."""
    rng = np.random.default_rng(7)
    names = _names()
    ML, MV = rng.uniform(0.05, 0.3, 90), rng.uniform(-0.1, 0.1, 90)
    tol = {"ML": TOL_ML, "MV": TOL_MV}[key]
    eng = {"ML": ML.copy(), "MV": MV.copy()}
    eng[key][17] += times * tol
    ctx = types.SimpleNamespace(params=None, model=types.SimpleNamespace(names=names),
                                stateo=np.zeros(36))
    if route == "paths":
        fake = types.SimpleNamespace(names=names, lengths=lambda th, thd: (eng["ML"], eng["MV"]))
        monkeypatch.setattr(op, "_cached", lambda params: fake)
        res = op.opensim_checks_7_1(ctx, {"ML": ML, "MV": MV})
    else:
        monkeypatch.setattr(om, "exported_osim", lambda ctx: "model.osim")
        monkeypatch.setattr(om, "evaluate", lambda src, params, req, **k: {
            "results": [(eng["ML"], eng["MV"])], "names": list(names)})
        res = om.opensim_checks_7_1_exported(ctx, {"ML": ML, "MV": MV})
    c = {c.name[:2]: c for c in res}
    assert c[key].tol == pytest.approx(tol, rel=1e-12)
    assert c[key].passed is ok and c["MV" if key == "ML" else "ML"].passed


# ---------------------------------------------------------------------------------- 9.2
@pytest.mark.parametrize("key", ["Mm", "Gm"])
@pytest.mark.parametrize("times, ok", TIMES)
def test_9_2_opensim_mass_matrix_and_gravity_tolerances_at_their_edge(monkeypatch, key, times,
                                                                      ok):
    """Tᵀ·M_osim·T and Tᵀ·G_osim within 64·eps·(the summed magnitudes |T|ᵀ|X|(|T|), here 300)
    plus the group's 128·eps·max(1, max|ref|) (group09._tol, as the task passes it)."""
    from verification_tasks.group09 import _tol
    rng = np.random.default_rng(9)
    M, G = rng.uniform(-0.5, 0.5, (18, 18)), rng.uniform(-40, 40, 18)
    sM, sG = np.full((18, 18), 300.0), np.full(18, 300.0)
    port = {"Mm": M[None], "Gm": G[None]}
    eng = {"Mm": M.copy(), "Gm": G.copy()}
    ref = eng[key]
    tol = K * EPS * 300.0 + 128 * EPS * max(1.0, float(np.abs(ref).max()))
    ref.flat[5] += times * tol
    monkeypatch.setattr(om, "exported_osim", lambda ctx: "model.osim")
    monkeypatch.setattr(om, "evaluate", lambda src, params, req, **k: {
        "results": [(eng["Mm"], sM), (eng["Gm"], sG)]})
    res = om.opensim_checks_9_2_exported(types.SimpleNamespace(params=None), port,
                                         np.zeros((1, 36)), _tol)
    c = {c.name[:2]: c for c in res}
    assert c[key].tol == pytest.approx(tol, rel=1e-9)
    assert c[key].passed is ok and c["Gm" if key == "Mm" else "Mm"].passed


# ---------------------------------------------------------------------------------- 11.1
@pytest.fixture(scope="module")
def truth_11():
    """What the stand-in engine answers for 11.1 when it agrees with the port: the port's own
    disc damping, disc stiffness, follower load, and at a seeded optimum stand-in (the golden α*
    of the thesis scenario, on the context's model) its Q − Gm, θ̈ and intervertebral loads; arbitrary moment arms and tensions for the muscles
    (the candidate's Q_muscle = MA·T) and an arbitrary dead load."""
    from verification_tasks.inputs import GOLDEN_DIR
    ctx = Context()
    m = ctx.model
    x = np.asarray(ctx.stateo, float)
    rng = np.random.default_rng(11)
    T = rng.uniform(1.0, 100.0, m.n_muscles)
    MA = rng.uniform(-0.05, 0.05, (18, m.n_muscles))
    kin0 = kinematics(ctx.params, np.r_[np.zeros(18), x[18:]])
    Kp = om._disc_stiffness_port(m)
    fm = om._follower(m)
    th = m                    # any model serves: the check and the stand-in use the same one
    with np.load(GOLDEN_DIR / "task_12_2.npz") as z:
        a = np.asarray(z["alpha_normal_58.1_200N"], float)
    sc = Scenario(n_starts=1)
    opt = types.SimpleNamespace(success=True, alpha=a, equilibrium_residual=0.0, reason="")
    ctx.memo(("opensim_model", "optimum"), lambda: (sc, th, opt))
    kr = kinematics(th.params, np.zeros(36))
    d = dynam(th.params, kr)
    r_port = generalized_force(th, kr, muscle_tension=th.fmax_N * a,
                               disc_moments=ivd_calcs(th.params, kr).moments) - d.Gm
    jl = intervertebral_loads(th, np.zeros(36), a, sc.q, sc.b)
    A = N_TO_GROUND
    sF, sM = om.joint_reaction_scales(th, a)
    t = {"Q_muscle": MA @ T, "MA": MA, "Q_load": rng.uniform(-50, 50, 18),
         "Q_disc0": disc_Q(m, kin0, ivd_calcs(ctx.params, kin0).moments), "K": Kp,
         "follower": load_Q(fm, kinematics(ctx.params, x)), "residual": r_port,
         "acc": state_derivative(th, np.zeros(36), a, sc.q, sc.b)[18:],
         "F": (A @ jl.force[..., None])[..., 0], "M": (A @ jl.joint_moment[..., None])[..., 0],
         "p": (A @ jl.origin[..., None])[..., 0]}
    scales = {k: 10.0 for k in ("Q_muscle", "MA", "Q_load", "Q_disc0", "K", "follower",
                                "residual")}
    tols = {"Q_muscle": K * EPS * 10.0, "MA": K * EPS * 10.0 * T.sum(),
            "Q_load": K * EPS * 10.0, "Q_disc0": K * EPS * 10.0,
            "K": 2 * (H ** 2 / 6 * C_PER_K * max(ctx.params.IKp, ctx.params.IKt))
            + 2 * K * EPS * 10.0 / H,
            "follower": K * EPS * 10.0, "residual": K * EPS * 10.0,
            "F": JR_K * float(sF.max()), "M": JR_K * float(sM.max()), "p": 64 * EPS * 1.0}
    tols["acc"] = float(np.linalg.norm(np.linalg.inv(d.Mm), 2)) * tols["residual"] * np.sqrt(18)
    return ctx, T, t, scales, tols


#: the check each engine answer feeds (name prefix)
CHECKS_11 = {"Q_muscle": "Q muscles vs OpenSim inverse dynamics",
             "MA": "Q muscles vs OpenSim moment arms", "Q_load": "Q dead load",
             "Q_disc0": "Q discs at θ = 0", "K": "disc stiffness", "follower": "Q follower load",
             "residual": "scenario optimum: Q − Gm", "acc": "scenario optimum: θ̈ at rest",
             "F": "intervertebral force", "M": "moment a spherical joint", "p": "point of the reaction"}


def _engine_11(t, scales, moved, names):
    """A stand-in for om.evaluate answering 11.1's requests from ``t`` with ``moved`` = [(key,
    flat index, amount), …] applied."""
    eng = {k: np.array(v, float, copy=True) for k, v in t.items()}
    for k, i, amount in moved or ():
        if k == "K":                  # Q(+h e_i) moved by amount·2h: the difference by amount
            eng["K_plus_bump"] = (i, amount * 2 * H)
        else:
            eng[k].flat[i] += amount

    def Qdisc(th):
        j = int(np.argmax(np.abs(th)))
        s = np.sign(th[j])
        q = th[j] * eng["K"][:, j]
        if "K_plus_bump" in eng and s > 0 and j == eng["K_plus_bump"][0] % 18:
            q = q.copy()
            q[eng["K_plus_bump"][0] // 18] += eng["K_plus_bump"][1]
        return q

    def evaluate(source, params, requests, **kw):
        out = []
        follower = isinstance(source, tuple) and source[1] is None
        for kind, args in requests:
            if kind == "Q" and args[0] == "muscles":
                out.append((eng["Q_muscle"], np.full(18, scales["Q_muscle"])))
            elif kind == "moment_arms":
                out.append((eng["MA"], np.full((18, 90), scales["MA"])))
            elif kind == "Q" and args[0] == "load":
                k = "follower" if follower else "Q_load"
                out.append((eng[k], np.full(18, scales[k])))
            elif kind == "Q" and args[0] == "discs" and len(args) == 3:
                out.append((eng["Q_disc0"], np.full(18, scales["Q_disc0"])))
            elif kind == "Q" and args[0] == "discs":
                out.append((Qdisc(np.asarray(args[1])), np.full(18, scales["K"])))
            elif kind == "equilibrium_residual":
                out.append((eng["residual"], np.full(18, scales["residual"])))
            elif kind == "accelerations":
                out.append(eng["acc"])
            elif kind == "joint_reactions":
                out.append((eng["F"], eng["M"], eng["p"]))
            else:
                raise AssertionError(kind)
        return {"results": out, "names": list(names)}
    return evaluate


def _run_11(monkeypatch, truth_11, moved):
    ctx, T, t, scales, _ = truth_11
    monkeypatch.setattr(om, "exported_osim", lambda ctx: "model.osim")
    monkeypatch.setattr(om, "evaluate", _engine_11(t, scales, moved, ctx.model.names))
    res = om.opensim_checks_11_1_exported(ctx, {"Q_muscle": t["Q_muscle"], "Q_load": t["Q_load"]},
                                          T)
    return {k: next(c for c in res if c.name.startswith(p)) for k, p in CHECKS_11.items()}, res


def test_11_1_stand_in_engine_agrees_with_the_port(monkeypatch, truth_11):
    """Unmoved, every check passes (the stand-in answers what each check compares with): the
    names check and the eleven comparisons."""
    named, res = _run_11(monkeypatch, truth_11, None)
    assert len(res) == len(CHECKS_11) + 1
    assert all(c.passed for c in res), [(c.name, c.error, c.tol) for c in res if not c.passed]


@pytest.mark.parametrize("times, ok", TIMES)
def test_11_1_opensim_tolerances_at_their_edge(monkeypatch, truth_11, times, ok):
    """Each of 11.1's OpenSim comparisons: the engine's answer moved on one entry by times × the
    tolerance written out from its derivation — K_ROUND = 64 on the summed magnitudes (10 here),
    Σ tensions for the moment arms, 2·(h²/6·1e3·K + 64·eps·scale/h) for the stiffness,
    ‖Mm⁻¹‖₂·√18 × the residual's for θ̈, 2·168·eps·Σ|terms| for the reactions, 64·eps·1 m for the
    reaction's point. Every answer moved at once, each feeding its own check (one call a move):
    at 2× every one of those checks fails, at 0.5× every one passes."""
    _, T, t, _, tols = truth_11
    # MA's entry (0, 2) moves the compared MA·T by the amount × T_2; K's (3, 2) via Q(+h e_2)
    moved = [(k, 3 * 18 + 2 if k == "K" else 2, times * tol / (T[2] if k == "MA" else 1.0))
             for k, tol in tols.items()]
    named, res = _run_11(monkeypatch, truth_11, moved)
    for key, c in named.items():
        assert c.tol == pytest.approx(tols[key], rel=1e-9), (key, c.tol, tols[key])
        assert c.passed is ok, (key, c.error, c.tol)
    assert res[0].passed                         # the names check


# ---------------------------------------------------------------------------------- 12.5
from verification_tasks.references import opensim_stability as st  # noqa: E402


@pytest.mark.parametrize("case", ["LAPACK only", "both error bounds"])
@pytest.mark.parametrize("times, ok", TIMES)
def test_12_5_opensim_eigenvalue_tolerance_at_its_edge(case, times, ok):
    """eigen_match's tol_i = |w_i|ᵀ(E_port + E_osim)|v_i|/|w_iᴴv_i| + κ_i·72·eps·‖J‖_F on a
    normal (diagonal) J, where w_i = v_i = e_i, κ_i = 1 and the first-order term is E_ii: the
    engine's eigenvalue i moved by times·tol_i gives the ratio times — with no entry-wise error
    (LAPACK's term alone, 72 eps for two eig calls), and with E_port = e, E_osim = 3e on the
    diagonal (both engines' errors count: one alone would be a quarter)."""
    lam = -np.arange(1.0, 37.0)
    J = np.diag(lam)
    nJ = float(np.linalg.norm(J, "fro"))
    e = np.zeros((36, 36)) if case == "LAPACK only" else np.diag(np.full(36, 1e-6))
    tol = np.diag(e) + np.diag(3 * e) + 72 * EPS * nJ
    Jo = J.copy()
    Jo[5, 5] += times * tol[5]
    em = st.eigen_match(J, e, Jo, 3 * e)
    assert em["ratio"] == pytest.approx(times, rel=1e-3)       # λ₆ = −6 rounds Δλ to ~1e−4
    assert (em["ratio"] <= 1.0) is ok


def _runs(q_reflex, q_intrinsic):
    """runs of opensim_checks_12_5: OpenSim's J(h), J(2h) = the port's (eigenvalues agree), and
    three simulations per export (A, A/2, accuracy 1e−4) whose q rows are given."""
    J = -np.diag(np.arange(1.0, 37.0))
    u = np.zeros((len(st.SIM_TIMES), 18))
    out = {}
    for mode, q in (("reflex", q_reflex), ("intrinsic", q_intrinsic)):
        sims = tuple((q * f, u) for f in (1.0, 0.5, 1.0))
        out[mode] = (J, J, np.zeros(18), sims)
    return out, {"reflex": J, "intrinsic": J}, {"reflex": 0 * J, "intrinsic": 0 * J}


def _checks_12_5(monkeypatch, runs, J, E, rates):
    """opensim_checks_12_5 with the rates of the three simulations per export given (the mode
    amplitude along OpenSim's trajectory is opensim_stability's, tested with the slow OpenSim
    runs); OpenSim's Jacobian error 0."""
    sims = {id(s): r for mode in runs for s, r in zip(runs[mode][3], rates[mode])}
    monkeypatch.setattr(st, "osim_jacobian_error", lambda *a, **k: np.zeros((36, 36)))
    monkeypatch.setattr(st, "mode_rate", lambda params, Jp, sim, A, k=None: (sims[id(sim)], 1.0 + 0j))
    return st.opensim_checks_12_5(None, runs, J, E)


@pytest.mark.parametrize("term", ["amplitude", "accuracy"])
@pytest.mark.parametrize("times, ok", TIMES)
def test_12_5_opensim_growth_rate_tolerance_at_its_edge(monkeypatch, term, times, ok):
    """The critical mode's growth rate r vs the port's max Re λ = 1: within 2·|r(A) − r(A/2)| +
    |r(accuracy 1e−4) − r(1e−5)| (O(A²) nonlinear error ≈ 4/3 of the amplitude difference, 2×
    also covering O(A); plus the integrator's). One term alone 0.01 1/s, r = 1 + times·(that
    tolerance)."""
    A = st.PERTURBATION_RAD
    q = np.full((len(st.SIM_TIMES), 18), 0.5 * A)
    runs, J, E = _runs(q, np.full((len(st.SIM_TIMES), 18), 20 * A))
    tol = 2 * 0.01 if term == "amplitude" else 0.01
    r = 1.0 + times * tol
    rates = {m: ((r, r - 0.01, r) if term == "amplitude" else (r, r, r + 0.01))
             for m in ("reflex", "intrinsic")}
    res = _checks_12_5(monkeypatch, runs, J, E, rates)
    rate = [c for c in res if "growth rate" in c.name]
    assert len(res) == 6 and len(rate) == 2
    for c in rate:
        assert c.tol == pytest.approx(tol, rel=1e-9) and c.passed is ok, (c.error, c.tol)


@pytest.mark.parametrize("times, ok", TIMES)
def test_12_5_opensim_stands_within_twice_the_perturbation(monkeypatch, times, ok):
    """The default export stands in OpenSim: max |q| over 2 s ≤ 2 × the 0.5° perturbation — a
    motion reaching times·2A."""
    A = st.PERTURBATION_RAD
    runs, J, E = _runs(np.full((len(st.SIM_TIMES), 18), times * 2 * A),
                       np.full((len(st.SIM_TIMES), 18), 20 * A))
    res = _checks_12_5(monkeypatch, runs, J, E, {m: (1.0, 1.0, 1.0) for m in runs})
    c = next(c for c in res if c.name.startswith("the default export") and "stands" in c.name)
    assert c.passed is ok, c.detail


@pytest.mark.parametrize("times, ok", [(2.0, True), (0.5, False)])
def test_12_5_opensim_falls_beyond_ten_times_the_perturbation(monkeypatch, times, ok):
    """The intrinsic-only export falls in OpenSim: max |q(2 s)| ≥ 10 × the perturbation — a
    motion reaching times·10A at 2 s."""
    A = st.PERTURBATION_RAD
    q = np.full((len(st.SIM_TIMES), 18), A)
    q[-1] = times * 10 * A
    runs, J, E = _runs(np.full((len(st.SIM_TIMES), 18), A), q)
    res = _checks_12_5(monkeypatch, runs, J, E, {m: (1.0, 1.0, 1.0) for m in runs})
    c = next(c for c in res if "falls in OpenSim" in c.name)
    assert c.passed is ok, c.detail


def test_12_5_opensim_runs_stopped_beyond_the_linear_range():
    """A run stops after the first output time beyond SIM_STOP_RAD = LINEAR_RANGE·A (the rate
    window's end, and the 'falls' limit of 10·A): the stop is exactly that, not a looser one."""
    A = st.PERTURBATION_RAD
    assert st.SIM_STOP_RAD == st.LINEAR_RANGE * A == 10 * A
    assert st.simulation_request()[1][3] == st.SIM_STOP_RAD
    assert st.simulation_request(A / 2)[1][3] == st.SIM_STOP_RAD   # absolute: A/2 holds k


def test_12_5_opensim_falls_when_its_run_stopped_early(monkeypatch):
    """A falling run that stopped at 1.5 s (its last output beyond 10·A) falls; a run of the
    standing export that stopped early does not stand, whatever its values; and runs at A/2 or
    at the coarse accuracy that end before the rate window of the run at A give a failing check,
    not an IndexError."""
    A = st.PERTURBATION_RAD
    n = len(st.SIM_TIMES)
    grow = A * np.exp(2.2 * np.asarray(st.SIM_TIMES))[:, None] * np.ones((1, 18))
    k_stop = int(np.flatnonzero(grow[:, 0] > st.SIM_STOP_RAD)[0])
    fall = grow[:k_stop + 1]                       # what simulate(stop_above=SIM_STOP_RAD) keeps
    assert k_stop + 1 < n and fall[-1, 0] > 10 * A
    u = np.zeros((n, 18))
    J = -np.diag(np.arange(1.0, 37.0))
    stand = np.full((n, 18), 0.5 * A)
    runs = {"reflex": (J, J, np.zeros(18), tuple((stand * f, u) for f in (1.0, 0.5, 1.0))),
            "intrinsic": (J, J, np.zeros(18), ((fall, u[:len(fall)]), (fall * 0.5, u[:len(fall)]),
                                               (fall, u[:len(fall)])))}
    E0 = {"reflex": 0 * J, "intrinsic": 0 * J}
    res = _checks_12_5(monkeypatch, runs, {"reflex": J, "intrinsic": J}, E0,
                       {m: (1.0, 1.0, 1.0) for m in runs})
    c = next(c for c in res if "falls in OpenSim" in c.name)
    assert c.passed and "stopped beyond 10" in c.detail, c.detail
    # the standing export's run stopped early (e.g. beyond 10·A, then back): it does not stand
    short = stand[:5]
    runs2 = dict(runs, reflex=(J, J, np.zeros(18), tuple((short * f, u[:5]) for f in (1.0, 0.5, 1.0))))
    res = _checks_12_5(monkeypatch, runs2, {"reflex": J, "intrinsic": J}, E0,
                       {m: (1.0, 1.0, 1.0) for m in runs2})
    c = next(c for c in res if c.name.startswith("the default export") and "stands" in c.name)
    assert not c.passed
    # the A/2 run ends before the window of the run at A (which holds all output times)
    runs3 = dict(runs, reflex=(J, J, np.zeros(18), ((stand, u), (stand[:3], u[:3]), (stand, u))))
    res = _checks_12_5(monkeypatch, runs3, {"reflex": J, "intrinsic": J}, E0,
                       {m: (1.0, 1.0, 1.0) for m in runs3})
    c = next(c for c in res if "reach the rate window" in c.name)
    assert not c.passed and "stopped after 3 and 8 output times" in c.detail, c.detail
