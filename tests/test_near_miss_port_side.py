"""Near misses of the port-side checks issue 30's first rounds left without one: task 12.5's
stability, equilibrium and OpenSim-gate checks, 10.1's small-angle ratio, the closed-form and
36×36 checks of 15.1, its delayed-equilibrium and sanity limits, and the solver and trunk
comparisons of 16.1. Each check function is called directly on a constructed input: the correct
answer sits inside the tolerance (0.5×) and a wrong one just outside (2×) fails, the tolerance
written out here from the derivation stated next to it in the task module — never taken from the
code, so a tolerance loosened tenfold lets the 2× answer through and the test goes red.

No task is run: the checks are pure functions of their inputs (split out of the task checks with
the behaviour unchanged); the model and the 12.1 reference are built once for the module.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from verification_tasks import group12 as g12
from verification_tasks.registry import Context

EPS = np.finfo(float).eps
CTOL = 1e-6        # fmincon's ConstraintTolerance default (docs/model.md §8)
MARGIN = 1e-6      # the stability margin, 1/s (Scenario().margin)


@pytest.fixture(scope="module")
def ctx():
    return Context()


# ============================================================================== 12.5
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_12_5_stability_constraint_at_its_edge(times, ok):
    """The optimiser's constraint Re λ ≤ −margin met to the constraint tolerance: max Re λ +
    1e−6 within 1e−6 — max Re λ = −1e−6 + times·1e−6."""
    c = g12.stability_constraint_checks(-MARGIN + times * CTOL, 1.0, 1.0)[0]
    assert c.name.startswith("max Re λ(Ji + Jd) + margin")
    assert c.passed is ok, (c.error, c.tol)


@pytest.mark.parametrize("times, ok", [(2.0, True), (0.5, False)])
def test_12_5_negative_beyond_round_off_at_its_edge(times, ok):
    """max Re λ < 0 beyond LAPACK's bound κ·eps·‖J‖₂ (κ = 30, ‖J‖₂ = 1e4: 6.7e−11 1/s): a real
    part of −2 bounds passes, one of −0.5 bound — negative, but not beyond round-off — fails (a
    check without the bound, or with it 10× smaller, passes it)."""
    bound = 30 * EPS * 1e4
    c = g12.stability_constraint_checks(-times * bound, 30.0, 1e4)[1]
    assert c.name.startswith("max Re λ(Ji + Jd) < 0 beyond round-off")
    assert c.passed is ok, (c.error, c.tol)


@pytest.mark.parametrize("part", ["step change", "LAPACK"])
@pytest.mark.parametrize("times, ok", [(2.0, True), (0.5, False)])
def test_12_5_central4_error_terms_at_their_edge(part, times, ok):
    """The accurate Jacobian's max Re λ plus its error — the change between h = 1e−3 and 5e−4
    and κ·eps·‖J‖₂ — must be ≤ 0: with one term alone worth 1e−7 1/s (the other 0), max Re λ
    = −2e−7 passes and −0.5e−7 fails (a term dropped or shrunk tenfold passes it)."""
    err = 1e-7
    if part == "step change":
        c = g12.central4_stability_check(-times * err, -times * err + err, 0.0, 1.0)
    else:
        c = g12.central4_stability_check(-times * err, -times * err, err / (EPS * 1e4), 1e4)
    assert c.name.startswith("max Re λ(central4 J) < 0")
    assert c.passed is ok, (c.error, c.tol)


@pytest.fixture(scope="module")
def alpha_12(ctx):
    """The thesis optimum α* of golden/task_12_2.npz (another machine's SLSQP; in equilibrium to
    7e−12 of the row-scaled tolerance's 1e−6, measured), the port's Aeq, beq and the 12.1
    reference's."""
    from spine_ref.physics.spineacc import constraints
    from verification_tasks.inputs import GOLDEN_DIR
    with np.load(GOLDEN_DIR / "task_12_2.npz") as z:
        a = np.asarray(z["alpha_normal_58.1_200N"], float)
    c = constraints(g12._thesis(ctx), 20.0, 2.0)
    Aeq_ref, beq_ref, cond, _ = g12._reference_12(ctx)
    return a, (c.Aeq, c.beq), (Aeq_ref, beq_ref, cond)


def _moved(A, a, row, target):
    """α + the least-norm step that moves row ``row`` of A·α by ``target`` (the others not)."""
    r = np.zeros(A.shape[0])
    r[row] = target
    return a + np.linalg.lstsq(A, r, rcond=None)[0]


@pytest.mark.parametrize("side", ["port", "reference"])
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_12_5_equilibrium_at_its_edge(ctx, alpha_12, side, times, ok):
    """max_i |θ̈_i|/s_i (s_i = max_j |Aeq_ij|) within 1e−6 plus round-off: the port's 12.3 bound
    1e3·eps·(90·max|Aeq| + max|beq|)/min s_i, the reference's 12.1 bound
    16·cond(Mm)·eps·(max|Aeq|·Σα + max|beq|)/min s_i. α* moved (least norm, along the side's own
    Aeq) so that the row of the smallest s_i is off by times × that tolerance × s_i."""
    a, (Ap, bp), (Ar, br, cond) = alpha_12
    if side == "port":
        s = np.max(np.abs(Ap), axis=1)
        tol = CTOL + 1e3 * EPS * (90 * np.abs(Ap).max() + np.abs(bp).max()) / s.min()
        A, k = Ap, 0
    else:
        s = np.max(np.abs(Ar), axis=1)
        tol = CTOL + 16 * cond * EPS * (np.abs(Ar).max() * a.sum() + np.abs(br).max()) / s.min()
        A, k = Ar, 1
    row = int(np.argmin(s))
    b = _moved(A, a, row, times * tol * s[row])
    c = g12.equilibrium_checks_12_5(ctx, b)[k]
    assert c.tol == pytest.approx(tol, rel=1e-6), (c.tol, tol)
    assert c.error == pytest.approx(times * tol, rel=1e-3), (c.error, times * tol)
    assert c.passed is ok


@pytest.mark.parametrize("module, caller, helpers", [
    ("group12", "checks_12_5", ("stability_constraint_checks", "central4_stability_check",
                                "equilibrium_checks_12_5", "opensim_gate")),
    ("group12", "checks_12_2", ("equilibrium_check_12_2",)),
    ("group12", "checks_12_6", ("hand_and_mass_checks_12_6",)),
    ("group10", "checks_10_1", ("small_angle_check",)),
    ("group15", "checks_15_1", ("closed_form_checks", "sys36_usable", "sys36_root_checks")),
    ("group15", "trunk_margin_checks", ("stability_margin_check",)),
    ("group16", "checks_16_1", ("solver_checks",)),
    ("group16", "model_checks_16_1", ("growth_check", "linear_response_checks")),
])
def test_the_helpers_are_the_tasks_checks(module, caller, helpers):
    """The tests here call the check helpers, not the tasks: each task's check function calls
    each helper once, so what they show holds for the task (the tasks' own runs:
    tests/test_verification_tasks.py::test_task)."""
    import importlib
    names = getattr(importlib.import_module(f"verification_tasks.{module}"), caller).__code__.co_names
    for fn in helpers:
        assert names.count(fn) == 1, fn


@pytest.mark.parametrize("case, run", [
    ("feasible", True),
    ("upper 0.5 ctol", True), ("upper 2 ctol", False),
    ("lower 0.5 ctol", True), ("lower 2 ctol", False),
    ("equilibrium not met", False),
    ("constraint 0.5", True), ("constraint 2", False),
    ("constraint inside the round-off", True),
])
def test_12_5_opensim_gate_at_its_edges(case, run):
    """OpenSim runs only at a feasible, stable α: bounds to ctol = 1e−6 on either side, the
    reference equilibrium met, max Re λ + margin ≤ ctol + the forward-difference bound fd of the
    critical eigenvalue — with fd = 0: max Re λ + margin = 0.5·ctol runs, 2·ctol does not; with
    fd = 1e−5 a point 0.5·fd past ctol runs (a gate without fd would refuse it)."""
    a = np.full(90, 0.5)
    eq_ok, mre, fd = True, -MARGIN, 0.0
    if case.startswith("upper"):
        a[3] = 1.0 + float(case.split()[1]) * CTOL
    elif case.startswith("lower"):
        a[7] = -float(case.split()[1]) * CTOL
    elif case == "equilibrium not met":
        eq_ok = False
    elif case.startswith("constraint inside"):
        fd = 1e-5
        mre = -MARGIN + CTOL + 0.5 * fd
    elif case.startswith("constraint"):
        mre = -MARGIN + float(case.split()[1]) * CTOL
    go, viol = g12.opensim_gate(a, eq_ok, mre, fd)
    assert go is run, (case, viol)


# ============================================================================== 10.1
@pytest.mark.parametrize("eps_i", [0, 2])
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_10_1_small_angle_ratio_at_its_edge(ctx, eps_i, times, ok):
    """The small-angle limit: |φn + ψz − r| ≤ ½|r|² + 16 eps per disc (the BCH term ½ψφ z×n ≤
    ¼|r|², doubled for the O(|r|³) rest). A candidate r + times·(½|r|² + 16 eps) along a unit
    vector on every disc (ψ = 0), r the reference rotation vector at the task's posture ε·u
    (ε = 1e−3 and 1e−5)."""
    from verification_tasks import group10 as g10
    from verification_tasks.references import swing_twist as st
    p = ctx.params
    th = g10.small_states()[eps_i, :18]
    r = st.relative_rotvec(th, p.lordosis_rad)
    bound = 0.5 * np.sum(r * r, axis=1) + 16 * EPS
    u = np.array([1.0, -2.0, 2.0]) / 3.0
    c = g10.small_angle_check(p, th, r + times * bound[:, None] * u, np.zeros(6),
                              g10.SMALL_EPS[eps_i])
    assert c.error == pytest.approx(times, rel=1e-6) and c.passed is ok, (c.error, c.tol)


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_10_1_small_angle_round_off_floor_at_its_edge(ctx, times, ok):
    """At θ = 0 (r = 0) the bound is its floor 16 eps: an angle vector of times·16 eps."""
    from verification_tasks import group10 as g10
    planar = np.zeros((6, 3))
    planar[:, 2] = times * 16 * EPS
    c = g10.small_angle_check(ctx.params, np.zeros(18), planar, np.zeros(6), 0.0)
    assert c.passed is ok, (c.error, c.tol)


# ============================================================================== 15.1
REL_TOL_15 = 1e-12      # brentq's crossing: ≈ 1e2·eps relative in ω, ×50 for θ and τ = θ/ω


def _closed_forms_15():
    """The candidate side of 15.1's closed-form checks written from the closed forms themselves
    (verification_tasks/references/closed_form_delay.py): the correct answer."""
    from verification_tasks import group15 as g15
    from verification_tasks.references.closed_form_delay import (scalar_margin,
                                                                 second_order_crossings)
    t, w = (np.array(v) for v in zip(*(g15.scalar_margin(a, b) for a, b in g15.SCALAR)))
    t2 = np.array([min(tt for _, tt in second_order_crossings(*p)) for p in g15.SECOND])
    return {"scalar_tau_m": t, "scalar_omega_c": w, "scalar_delay_independent": np.ones(2),
            "second_tau_m": t2,
            "block_tau_m": np.array([min(scalar_margin(-1.0, -2.0)[0], t2[0])])}


@pytest.mark.parametrize("key, prefix", [("scalar_tau_m", "scalar τm"), ("scalar_omega_c", "scalar ω"),
                                         ("second_tau_m", "second-order τm"),
                                         ("block_tau_m", "block-diagonal τm")])
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_15_1_closed_form_tolerance_at_its_edge(key, prefix, times, ok):
    """REL_TOL 1e−12: the largest entry of the closed-form answer moved by times·1e−12 relative
    (compare's relative error is to the largest |reference|)."""
    from verification_tasks import group15 as g15
    out = _closed_forms_15()
    assert all(c.passed for c in g15.closed_form_checks(out))
    out[key] = out[key].copy()
    out[key][int(np.argmax(np.abs(out[key])))] *= 1 + times * REL_TOL_15
    c = next(c for c in g15.closed_form_checks(out) if c.name.startswith(prefix))
    assert c.passed is ok, (c.error, c.tol)


@pytest.mark.parametrize("which", ["Re s", "ω_c"])
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_15_1_sys36_root_checks_at_their_edge(which, times, ok):
    """The 36×36 system's root at τm: |Re s| ≤ 1e−9 1/s and ω_c = Im s to 1e−9 relative
    (Newton-polished root, brentq's crossing; ω_c = 2.307 rad/s of the system, a conjugate
    pair and a root far left as the other returned roots)."""
    from verification_tasks import group15 as g15
    w = 2.3073159505468777
    re, wc = 0.0, w
    if which == "Re s":
        re = times * 1e-9
    else:
        wc = w * (1 + times * 1e-9)
    roots = np.array([re + 1j * w, re - 1j * w, -0.3 + 0.1j, -0.3 - 0.1j])
    c = g15.sys36_root_checks(roots, wc)[0 if which == "Re s" else 1]
    assert c.passed is ok, (c.name, c.error, c.tol)


@pytest.mark.parametrize("tm, ok", [(0.0005, False), (0.002, True), (5.0, True), (20.0, False),
                                    (math.inf, False), (math.nan, False)])
def test_15_1_sys36_tau_gate_at_its_edges(tm, ok):
    """The 36×36 τm usable in [1 ms, 10 s]: 0.5× and 2× either end."""
    from verification_tasks import group15 as g15
    assert g15.sys36_usable(tm) is ok


XBAR_TOL = 1e-9         # rad/s²: drift ≤ r·t²/2 = 1.3e−8 rad in 5 s, < 1e−4 of the 0.01° push


@pytest.mark.parametrize("channel", ["θ̈", "θ̇"])
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_15_1_delayed_equilibrium_tolerance_at_its_edge(ctx, monkeypatch, channel, times, ok):
    """xbar_check: max(max|θ̈(x̄)|, 1e3·max|θ̇̄|) within 1e−9 rad/s² plus the reference's
    round-off (3e−9 here: the size trunk_rhs reports at the thesis x̄). The reference's
    acceleration is replaced by a constructed one (the check's arithmetic is under test; the
    reference itself is task 15.1's and 16.1's): θ̈ = times·tol on one DOF, or θ̇̄ = times·tol/1e3
    with θ̈ = 0 (the 1e3 1/s weight: a θ̇̄ of 1e−12 rad/s counts as 1e−9 rad/s²)."""
    from verification_tasks import group15 as g15
    scale = 3e-9
    tol = XBAR_TOL + scale
    qdd = np.zeros(18)
    xbar = np.zeros(36)
    if channel == "θ̈":
        qdd[4] = -times * tol
    else:
        xbar[18 + 4] = times * tol / 1e3
    monkeypatch.setattr(g15, "resting_acceleration",
                        lambda *a, **k: (qdd, scale, {"sum_T_N": 0.0}))
    c = g15.xbar_check(ctx, g15.THESIS_CASE, g15.THESIS_LOAD, xbar, alpha=np.full(90, 0.1))
    assert c.tol == pytest.approx(tol, rel=1e-12)
    assert c.passed is ok, (c.error, c.tol)


def _two_state(omega):
    """diag(ẋ = −ω x(t − τ), ẏ = −y): the first block crosses at ω with τm = π/(2ω) (jω + ω·e^(−jπ/2)
    = 0); the second keeps σmax(Δ) = |jω + 1| and σmin/σmax a 2×2 ratio (a 1×1 matrix has
    σmin/σmax = 1 always)."""
    return np.diag([0.0, -1.0]), np.diag([-omega, 0.0]), math.pi / (2 * omega)


@pytest.mark.parametrize("times, ok", [(0.5, False), (2.0, True)])
def test_15_1_sanity_minimum_delay_at_its_edge(times, ok):
    """τm ≥ 10 ms (a sixth of the 60 ms reflex floor; bounds the simulation's steps): a system
    whose exact margin is times·10 ms."""
    from verification_tasks import group15 as g15
    w = math.pi / (2 * times * 0.01)
    Ji, Jd, tm = _two_state(w)
    sane, why = g15.delay_inputs_sanity(Ji, Jd, tm, w)
    assert sane is ok, why


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_15_1_sanity_singular_ratio_at_its_edge(times, ok):
    """(τm, ω_c) a root: σmin/σmax(Δ(jω_c)) ≤ 1e−8 (1e4 × the full check's 1e−12). The delay
    moved to τm·(1 + δ): |Δ₁₁| = ω·|1 − e^(−jπδ/2)| ≈ ωπδ/2, σmax = √(ω² + 1), so δ =
    2·r·√(ω² + 1)/(ωπ) gives the ratio r = times·1e−8."""
    from verification_tasks import group15 as g15
    w = 3.0
    Ji, Jd, tm = _two_state(w)
    d = 2 * times * 1e-8 * math.sqrt(w * w + 1) / (w * math.pi)
    assert g15.singular_ratio(Ji, Jd, tm * (1 + d), w) == pytest.approx(times * 1e-8, rel=1e-6)
    sane, why = g15.delay_inputs_sanity(Ji, Jd, tm * (1 + d), w)
    assert sane is ok, why


@pytest.mark.parametrize("which, ok", [("first crossing", True), ("second crossing", False),
                                       ("negative frequency", False)])
def test_15_1_sanity_phase_on_both_sides(which, ok):
    """The phase ω_c·τm of the first crossing lies in [0, 2π]: the same root one period later
    (τm + 2π/ω, phase π/2 + 2π) and its mirror (ω → −ω, phase −π/2) are roots of Δ too, and are
    refused; only the first crossing passes."""
    from verification_tasks import group15 as g15
    w = 3.0
    Ji, Jd, tm = _two_state(w)
    tau, om = {"first crossing": (tm, w), "second crossing": (tm + 2 * math.pi / w, w),
               "negative frequency": (tm, -w)}[which]
    assert g15.singular_ratio(Ji, Jd, tau, om) < 1e-14
    sane, why = g15.delay_inputs_sanity(Ji, Jd, tau, om)
    assert sane is ok, why


# ============================================================================== 16.1
SAFETY = 10.0           # the stated safety factor over the solver's local error (measured ≤ 4×)


@pytest.fixture(scope="module")
def exact_16():
    """The exact solution of 16.1's unit problem (piecewise polynomial) and, for the scalar and
    36-state problems, stand-ins of the same size and grid (the sympy and block-expm solutions
    cost 0.3 s and 6 s; the checks' tolerances are fixed, or a function of max|x| only)."""
    from verification_tasks import group16 as g16
    from verification_tasks.references.linear_dde_exact import unit_delay_decay
    X = np.outer(np.linspace(-1.0, 2.17, 36), np.cos(g16.T_36))
    return unit_delay_decay(g16.T_UNIT), np.exp(-g16.T_SCAL) * np.cos(2 * g16.T_SCAL), X


@pytest.mark.parametrize("key, k", [("unit_x", 0), ("scalar_x", 1), ("sys36_x", 2)])
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_16_1_solver_tolerances_at_their_edge(exact_16, key, k, times, ok):
    """10 × (AbsTol 1e−6 + RelTol 1e−3·max|x|) of dde23's defaults (max|x| = 1 for the unit and
    scalar problems, max|X| = 2.17 for the 36-state one): the exact solution with one sample
    moved by times × that."""
    from verification_tasks import group16 as g16
    ref = exact_16[k]
    tol = SAFETY * (1e-6 + 1e-3 * (1.0 if k < 2 else float(np.abs(ref).max())))
    out = {"unit_x": exact_16[0], "scalar_x": exact_16[1], "sys36_x": exact_16[2]}
    out[key] = np.array(ref, float, copy=True)
    out[key].flat[7] += times * tol
    c = g16.solver_checks(out, exact_16)[k]
    assert c.tol == pytest.approx(tol, rel=1e-12)
    assert c.passed is ok, (c.name, c.error, c.tol)


def _linear_16(n=36, k=201):
    """A linear response about x̄ (36,): a decaying oscillation per state, max 1.7e−4 rad (the
    0.01° disturbance), and the nonlinear runs that are exactly linear (odd in δ), x(0) = x̄."""
    t = np.linspace(0.0, 1.0, k)
    rng = np.random.default_rng(16)
    xbar = rng.normal(size=n) * 1e-3
    lin = xbar[:, None] + np.outer(rng.uniform(-1, 1, n) * 1.7e-4, np.exp(-t) * np.cos(5 * t))
    return xbar, lin, 2 * xbar[:, None] - lin


@pytest.mark.parametrize("part", ["even", "odd", "forward difference"])
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_16_1_linear_response_tolerances_at_their_edge(part, times, ok):
    """The small-perturbation checks, relative to the linear response's max|x − x̄|: the
    response vs the linear DDE 1e−3 (quadratic remainder δ·|f''|/|f'| with a ratio ≤ 6), the odd
    part 1e−4 (cubic remainder and three runs' 10·RelTol), the even part 1e−3 (quadratic
    remainder ~2e−4, ×5), the forward-difference linear prediction 1e−3 (its stated bound).
    'even': a quadratic term of times·1e−3 added to both ±δ runs (moves the response and the even
    part, not the odd part); 'odd': an odd term of times·1e−4 (moves the odd part; the response
    by the same 1e−4, inside its 1e−3); 'forward difference': the FD prediction off by
    times·1e−3."""
    from verification_tasks import group16 as g16
    xbar, lin, linm = _linear_16()
    scale = float(np.abs(lin - xbar[:, None]).max())
    nl_0 = np.repeat(xbar[:, None], lin.shape[1], axis=1)
    nl_p, nl_m, linf = lin.copy(), linm.copy(), lin.copy()
    bump = np.zeros_like(lin)
    bump[5, 60] = scale
    if part == "even":
        nl_p += times * 1e-3 * bump
        nl_m += times * 1e-3 * bump
    elif part == "odd":
        nl_p += times * 1e-4 * bump
        nl_m -= times * 1e-4 * bump
    else:
        linf += times * 1e-3 * bump
    res = g16.linear_response_checks(nl_p, nl_m, nl_0, lin, linm, linf, xbar)
    assert [c.name[:40] for c in res] == [
        "trunk at 0.99·τm, 1 s, 0.01° (no clippin", "trunk at 0.99·τm: odd part ½(x(+δ) − x(−",
        "trunk at 0.99·τm: nonlinear response is ", "trunk at 0.99·τm: forward-difference (Ji"]
    resp, odd, even, fd = (c.passed for c in res)
    if part == "even":
        assert (resp, odd, even, fd) == (ok, True, ok, True), [(c.error, c.tol) for c in res]
    elif part == "odd":
        assert (resp, odd, even, fd) == (True, ok, True, True), [(c.error, c.tol) for c in res]
    else:
        assert (resp, odd, even, fd) == (True, True, True, ok), [(c.error, c.tol) for c in res]


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_16_1_growth_rate_tolerance_at_its_edge(times, ok):
    """The late growth rate vs the rightmost root's real part, 3 % relative (contamination by
    the non-growing modes ≲ 1.3 % of s, ×2): a rate off by times·3 %."""
    from verification_tasks import group16 as g16
    s = 0.4
    c = g16.growth_check(s * (1 + times * 0.03), s, 0.1, {"asymmetry": 0.1, "n_pairs": 45})
    assert c.passed is ok, (c.error, c.tol)


# ============================================================================== 12.1, 12.2, 12.6
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_12_2_equilibrium_premise_at_its_edge(ctx, alpha_12, times, ok):
    """12.2's premise (α* is an equilibrium): the reference side's row-scaled residual within
    1e−6 + 16·cond(Mm)·eps·(max|Aeq|·Σα + max|beq|)/min s_i (12.1's bound), α* moved along the
    reference Aeq so that the row of the smallest s_i is off by times × that tolerance × s_i."""
    a, _, (Ar, br, cond) = alpha_12
    s = np.max(np.abs(Ar), axis=1)
    tol = CTOL + 16 * cond * EPS * (np.abs(Ar).max() * a.sum() + np.abs(br).max()) / s.min()
    row = int(np.argmin(s))
    c = g12.equilibrium_check_12_2(ctx, "normal_58.1", 200.0, _moved(Ar, a, row, times * tol * s[row]))
    assert c.tol == pytest.approx(tol, rel=1e-6)
    assert c.error == pytest.approx(times * tol, rel=1e-3) and c.passed is ok


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_12_1_equilibrium_alpha_check_at_its_edge(ctx, alpha_12, times, ok):
    """12.1's direct check: the α solving the candidate's Aeq·α = beq (bounded least squares)
    gives θ̈ = 0 of the nonlinear model to its least-squares residual plus 1e3·eps·(max|Aeq|·Σα +
    max|beq|) (≈ 90 cancelling muscle terms). A candidate beq off by times × that on one row
    (the reference's Aeq, beq otherwise): its α leaves that row's θ̈ at the offset."""
    _, _, (Ar, br, _) = alpha_12
    alpha0, _ = g12._equilibrium_alpha(Ar, br)
    bound = 1e3 * EPS * (np.abs(Ar).max() * alpha0.sum() + np.abs(br).max())
    b = br.copy()
    b[3] += times * bound
    out = {"Aeq": Ar, "beq": b, "A": -np.eye(90), "B": np.zeros(90)}
    c = next(c for c in g12.checks_12_1(ctx, out) if c.name.startswith("θ̈ = 0 at x̄"))
    # the check adds its own least-squares residual (≈ 2e−3 of the bound here)
    assert c.tol == pytest.approx(bound, rel=1e-2), (c.tol, bound)
    assert c.error == pytest.approx(times * bound, rel=0.05), (c.error, c.tol)
    assert c.passed is ok


@pytest.fixture(scope="module")
def masses_12(ctx):
    return g12._ref_masses(g12._thesis(ctx))


@pytest.mark.parametrize("which", ["hand power", "masses"])
@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_12_6_hand_power_and_masses_at_their_edge(masses_12, which, times, ok):
    """12.6: the 3-muscle hand case's P to 8 ulp of P (three terms of ≤ 4 roundings), the
    muscle masses to 40 eps relative of the reference ρ·PCSA·x0 (x0 ≲ 32 eps + 3 products)."""
    from verification_tasks.references.hand_costfun import HAND_POWER
    m_ref = masses_12
    P, masses = HAND_POWER, m_ref.copy()
    if which == "hand power":
        P = HAND_POWER * (1 + times * 8 * EPS)
    else:
        masses[int(np.argmax(masses))] *= 1 + times * 40 * EPS
    c = g12.hand_and_mass_checks_12_6(P, masses, m_ref)[0 if which == "hand power" else 1]
    assert c.passed is ok, (c.name, c.error, c.tol)


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_15_1_stability_margin_premise_at_its_edge(times, ok):
    """15.1's premise on the candidate's optimum: max Re λ + 1e−6 within 1e−6 (the optimiser's
    margin and ConstraintTolerance) — max Re λ = −1e−6 + times·1e−6."""
    from verification_tasks import group15 as g15
    c = g15.stability_margin_check("normal_58.1", -MARGIN + times * CTOL)
    assert c.passed is ok, (c.error, c.tol)
