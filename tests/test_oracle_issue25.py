"""Issue 25 (oracle side): the relaxed checks of 12.2, 15.1 and 16.1 accept correct candidates that
legitimately differ from spine_ref (their own optimiser, finite-difference Jacobian, DDE solver)
and still reject near-miss wrong ones; ``oracle compare`` never raises on arrays of the declared
shapes and dtypes.

The default run keeps what costs seconds (the reference integrator's order, the property test on
the cheap tasks, the heavy tasks' gate); the near-miss tests of 12.2, 15.1 and 16.1 need the
thesis optimum (a 5-start optimisation) and Chen sweeps and are slow-marked (≈ 3 min together).
Their bands are in the default run on closed-form cases: tests/test_near_miss_bands.py (the band
builders split out of the tasks: group15.crossing_checks, tau_band, bracket_factor, singular_band,
crossing_sensitivity, max_re_check; group12.twin_spread_band, stable_check;
group16.pipeline_band_checks)."""
import math

import numpy as np
import pytest
import scipy.integrate as si
from hypothesis import HealthCheck, given, settings, strategies as st

from spine_ref.harness import oracle
from verification_tasks import group12 as g12
from verification_tasks import group15 as g15
from verification_tasks import group16 as g16
from verification_tasks.references.linear_dde_exact import linear_exact, trunk_like_delay_system
from verification_tasks.registry import ERROR, Context


@pytest.fixture(scope="module")
def ctx():
    return Context()


# ---------------------------------------------------------------------------------------------
# 16.1: the pipeline's reference and D on the candidate's grid
def test_rk4_reference_is_fourth_order_against_block_expm():
    """The pipeline's reference integrator against the exact block-expm method of steps (36
    states, τ = 0.5, 4 s): error falls ≈ 16× per halving of h (the numbers in its docstring)."""
    A, B, h = g16._sys36()
    errs = []
    for M in (8, 16):
        t, X, _, _ = g16.rk4_linear_dde(A, B, 0.5, 4.0, h, M=M)
        k = slice(M // 2, None, M)                    # mid-interval times 0.25, 0.75, … s
        ex = linear_exact(A, B, 0.5, t[k], np.zeros(36), y0=h)
        errs.append(float(np.abs(X[:, k] - ex).max()))
    assert errs[1] < 1e-8 * 2.17 and 10 < errs[0] / errs[1] < 24, errs


def _method_of_steps(Ji, Jd, tau, t_end, x0, rtol, atol):
    """A DDE solved another way: scipy's DOP853 interval by interval (method of steps), the
    delayed term from the previous interval's dense output — not spine_ref's solve_dde."""
    n = len(x0)
    sols, t0, x = [], 0.0, np.asarray(x0, float)
    while t0 < t_end - 1e-12:
        t1 = min(t0 + tau, t_end)
        prev = sols[-1] if sols else None
        fun = (lambda t, y, p=prev: Ji @ y + (Jd @ p(t - tau) if p is not None else 0.0))
        r = si.solve_ivp(fun, (t0, t1), x, method="DOP853", rtol=rtol, atol=atol,
                         dense_output=True)
        sols.append(r.sol)
        t0, x = t1, r.y[:, -1]
    edges = np.array([s.t_min for s in sols] + [sols[-1].t_max])

    def at(t):
        t = np.atleast_1d(t)
        k = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(sols) - 1)
        out = np.empty((n, t.size))
        for j in np.unique(k):
            out[:, k == j] = sols[j](t[k == j])
        return out
    return at


@pytest.fixture(scope="module")
def other_solver_1p25():
    Ji, Jd = trunk_like_delay_system()
    from spine_ref.analysis.tdinvest import tdinvest
    tm = tdinvest(Ji, Jd).tau_m
    x0 = np.zeros(36)
    x0[0] = math.radians(0.01)
    t = g16.pipeline_grid(1.25)
    sol = _method_of_steps(Ji, Jd, 1.25 * tm, 20.0, x0, 1e-9, 1e-13)
    D, _ = g16.d_formula(t, sol(t))
    return t, D, (Ji, Jd, tm, x0)


@pytest.mark.slow
def test_pipeline_other_solver_on_the_input_grid_passes(ctx, other_solver_1p25):
    from spine_ref.analysis.stability_metrics import stability_trend
    t, D, _ = other_solver_1p25
    slope = stability_trend(t, D, n_windows=g16.PIPE_WINDOWS, skip_first=g16.PIPE_SKIP).slope
    res = g16.pipeline_checks(ctx, 1.25, +1, t, D, np.array([slope]))
    assert all(c.passed for c in res), [(c.name, c.detail) for c in res if not c.passed]


@pytest.mark.slow
@pytest.mark.parametrize("wrong", ["D = 1", "falls", "other length", "delay +1%"])
def test_pipeline_wrong_candidates_fail_without_raising(ctx, other_solver_1p25, wrong):
    t, D, (Ji, Jd, tm, x0) = other_solver_1p25
    slope = np.array([0.1])
    if wrong == "delay +1%":                        # the DDE solved with the delay off by 1 %
        tg, X, FR, FL = g16.rk4_linear_dde(Ji, Jd, 1.01 * 1.25 * tm, 20.0, x0)
        D, _ = g16.d_formula(t, g16.hermite_at(tg, X, FR, FL, t))
        from spine_ref.analysis.stability_metrics import stability_trend
        slope = np.array([stability_trend(t, D, n_windows=g16.PIPE_WINDOWS,
                                          skip_first=g16.PIPE_SKIP).slope])
    elif wrong == "D = 1":
        D = np.ones_like(D)
    elif wrong == "falls":
        D, slope = D[::-1].copy(), np.array([-0.1])
    else:
        t, D = np.linspace(0, 20, 300), np.ones(300)
    res = g16.pipeline_checks(ctx, 1.25, +1, t, D, slope)
    assert not all(c.passed for c in res)


@pytest.mark.slow
def test_pipeline_inputs_give_the_grid_and_the_pinned_optimum(ctx):
    from verification_tasks.oracle_inputs import task_inputs
    ins = task_inputs("16.1", ctx)
    gold = oracle.golden_values("16.1")
    for f in ("0p5", "1p25"):
        assert ins[f"pipeline_{f}_t_grid"].shape == gold[f"pipeline_{f.replace('p', '.')}_t"].shape
    assert ins["alpha"].shape == (90,) and float(ins["tau_m_s"]) > 0.2
    pin = g16.pinned_16_1(ctx)
    assert pin["n_pairs"] == 45 and pin["asymmetry"] > 0      # the asymmetry the growth relies on


# ---------------------------------------------------------------------------------------------
# 12.2: the optimum, not only a feasible point
@pytest.fixture(scope="module")
def thesis(ctx):
    rec = g12.thesis_optimum(ctx)
    return rec, np.asarray(rec["result"].alpha, float)


def _nullspace_step(problem, a, direction):
    """A step along ``direction`` projected onto the null space of the equilibrium rows, on the
    free activations only (α stays an equilibrium and in bounds for a small step)."""
    free = (a > 1e-3) & (a < 1 - 1e-3)
    A = problem.Aeq[:, free]
    d = direction[free]
    d = d - A.T @ np.linalg.lstsq(A @ A.T, A @ d, rcond=None)[0]
    out = np.zeros_like(a)
    out[free] = d
    return out


def _opt_checks(ctx, a, load=200.0, case="normal_58.1"):
    return {c.name.split(": ", 1)[1][:12]: c for c in g12.optimum_checks(ctx, case, load, a, "k")}


@pytest.mark.slow
def test_optimum_checks_pass_the_port_and_another_machines_optimum(ctx, thesis):
    """The port's α* and the golden α* (another machine's SLSQP path, 5e−6 away) both pass."""
    _, a = thesis
    for alpha in (a, oracle.golden_values("12.2")["alpha_normal_58.1_200N"]):
        cs = g12.optimum_checks(ctx, "normal_58.1", 200.0, np.asarray(alpha, float), "k")
        assert all(c.passed for c in cs), [(c.name, c.value, c.tol) for c in cs if not c.passed]


@pytest.mark.slow
def test_feasible_point_with_1_percent_more_power_fails(ctx, thesis):
    rec, a = thesis
    from spine_ref.physics.costfun import costfun
    _, g = costfun(a, rec["problem"].masses)
    d = _nullspace_step(rec["problem"], a, g)
    P0 = g12._hand_power(a, g12._ref_masses(rec["model"]))
    lo, hi = 0.0, 1.0 / max(np.abs(d).max(), 1e-300) * 1e-3
    for _ in range(60):                              # the step that raises P by 1 %
        mid = 0.5 * (lo + hi)
        P = g12._hand_power(np.clip(a + mid * d, 0, 1), g12._ref_masses(rec["model"]))
        lo, hi = (mid, hi) if P < 1.01 * P0 else (lo, mid)
        if hi == lo:
            break
    b = np.clip(a + hi * d, 0, 1)
    cs = _opt_checks(ctx, b)
    assert not cs["optimal — |P"].passed, cs["optimal — |P"].detail


@pytest.mark.slow
def test_the_equilibrium_lp_point_is_not_an_optimum(ctx):
    Aeq, beq, _, _ = g12._reference_12(ctx)
    b, _ = g12._equilibrium_alpha(Aeq, beq)
    assert not all(c.passed for c in g12.optimum_checks(ctx, "normal_58.1", 200.0, b, "k"))


@pytest.mark.slow
def test_an_optimal_but_unstable_alpha_fails(ctx, thesis):
    """A step into the unstable side along ∇Re λ₁ (kept an equilibrium): the power stays within
    the tolerance (moving into the infeasible side lowers P by ≈ μ·Δλ), the stability check
    fails."""
    rec, a = thesis
    problem = rec["problem"]
    _, _, vl, vr = g12._eig_condition(problem.jacobian(a))
    w, v = vl[:, 0], vr[:, 0]
    g_lam = np.real(np.einsum("a,mab,b->m", w.conj(), problem.Ja_total, v) / (w.conj() @ v))
    d = _nullspace_step(problem, a, g_lam)
    d /= float(d @ g_lam)                             # Re λ₁ rises by ≈ the step length
    b = a + 2e-5 * d
    cs = _opt_checks(ctx, b)
    assert cs["optimal — |P"].passed, cs["optimal — |P"].detail
    assert not cs["stable — max"].passed, cs["stable — max"].detail


# ---------------------------------------------------------------------------------------------
# 15.1: the delay margin recomputed at the candidate's own α
@pytest.fixture(scope="module")
def margin(ctx, thesis):
    rec, a = thesis
    from spine_ref.analysis.tdinvest import tdinvest
    Ji, Jd = rec["problem"].jacobian_parts(a)
    dm = tdinvest(Ji, Jd)
    mre = float(np.max(np.linalg.eigvals(Ji + Jd).real))
    return a, Ji, Jd, dm, mre


def _margin_checks(ctx, a, tm, wc, mre):
    cs, _ = g15.trunk_margin_checks(ctx, "normal_58.1", tm, wc, mre, a, "test")
    return cs


@pytest.mark.slow
def test_margin_of_a_candidate_with_its_own_jacobian_passes(ctx, margin):
    """A candidate whose Jacobian is another forward difference (step δ·(1 + 1e−6): the same
    truncation, other round-off) reports its own τm, ω_c, max Re λ: all pass."""
    from spine_ref.analysis.jacobians import jacobian_pieces
    from spine_ref.analysis.tdinvest import tdinvest
    a = margin[0]
    rec = g12.thesis_optimum(ctx)
    p = rec["pieces"]
    own = jacobian_pieces(rec["model"], p.q, p.b, p.Gp, p.Gd, step=p.step * (1 + 1e-6))
    Ji, Jd = own.Ji(a), own.Jd(a)
    dm = tdinvest(Ji, Jd)
    cs = _margin_checks(ctx, a, dm.tau_m, dm.omega_c, float(np.max(np.linalg.eigvals(Ji + Jd).real)))
    assert all(c.passed for c in cs), [(c.name, c.value, c.tol, c.detail) for c in cs if not c.passed]


@pytest.mark.slow
@pytest.mark.parametrize("wrong", ["tau x 1.01", "delayed part +1%", "omega 2x band",
                                   "Ji alone"])
def test_margin_near_misses_fail(ctx, margin, wrong):
    from spine_ref.analysis.tdinvest import tdinvest
    a, Ji, Jd, dm, mre = margin
    tm, wc = dm.tau_m, dm.omega_c
    if wrong == "tau x 1.01":
        tm *= 1.01
    elif wrong == "Ji alone":                       # the margin of Ji without the reflex part
        d2 = tdinvest(Ji, np.zeros_like(Jd))
        tm, wc = d2.tau_m, d2.omega_c
    elif wrong == "delayed part +1%":
        d2 = tdinvest(Ji, 1.01 * Jd)
        tm, wc = d2.tau_m, d2.omega_c
    else:
        cs = _margin_checks(ctx, a, tm, wc, mre)
        c = next(c for c in cs if "ω_c vs Im s" in c.name)
        wc = wc * (1 + 2 * c.tol) if c.passed else wc
    cs = _margin_checks(ctx, a, tm, wc, mre)
    assert not all(c.passed for c in cs)


def test_15_1_without_the_candidates_12_2_file_says_so(ctx):
    c2 = Context()
    c2.memo(g15.CANDIDATE_12_2, lambda: "no task_12_2 file")
    a, where = g15.candidate_alpha(c2, "normal_58.1")
    assert a is None and "task_12_2" in where


# ---------------------------------------------------------------------------------------------
# never raise, never hang
CHEAP = [t for t in ("1.1", "2.1", "2.5", "3.1", "4.1", "5.1", "6.1", "7.1", "7.2", "8.1", "8.2",
                     "9.2", "9.4", "10.1", "10.2", "12.1", "12.3", "12.4", "13.1", "14.1")]
HEAVY = ["12.2", "12.5", "12.6", "15.1", "16.1"]
GATED = ["nan", "inf", "-inf", "huge"]                 # refused before any check runs


def _fill(shape, dtype, kind, gold, rng):
    if dtype == "string":
        return gold
    if dtype == "bool":
        return rng.integers(0, 2, shape).astype(bool)
    v = {"nan": np.nan, "inf": np.inf, "-inf": -np.inf, "zeros": 0.0, "huge": 1e300,
         "equal": 0.3, "big": 1e5, "neg": -1.0}.get(kind)
    if v is not None:
        return np.full(shape, v)
    return rng.standard_normal(shape) * 10.0 ** rng.integers(-3, 4)


def _compare_filled(tmp_path, ctx, tid, kind, seed=0):
    rng = np.random.default_rng(seed)
    exp, gold = oracle.expected_arrays(tid), oracle.golden_values(tid)
    arr = {oracle.matlab_name(k): _fill(s, dt, kind, gold[k], rng) for k, (s, dt) in exp.items()}
    d = tmp_path / f"{tid}_{kind}_{seed}"
    d.mkdir()
    oracle.save_arrays(d / f"{oracle.task_file_stem(tid)}.npz", arr)
    return oracle.compare(d, only=[tid], progress=lambda m: None, ctx=ctx)[0]



@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(tid=st.sampled_from(CHEAP),
       kind=st.sampled_from(GATED + ["zeros", "equal", "random", "big", "neg"]),
       seed=st.integers(0, 3))
def test_compare_never_raises_on_cheap_tasks(tmp_path_factory, tid, kind, seed):
    r = _compare_filled(tmp_path_factory.mktemp("p"), _CTX, tid, kind, seed)
    assert r.status != ERROR, r.message
    assert r.checks and all(c.name for c in r.checks)


@pytest.mark.parametrize("tid", HEAVY)
@pytest.mark.parametrize("kind", GATED)
def test_heavy_tasks_refuse_non_finite_and_huge_arrays_fast(tmp_path, tid, kind):
    r = _compare_filled(tmp_path, _CTX, tid, kind)
    assert r.status == "fail" and "\n" not in r.checks[0].name, r.message
    assert r.seconds == 0.0 or r.seconds < 5


@pytest.mark.slow
@pytest.mark.parametrize("tid", HEAVY + CHEAP)
@pytest.mark.parametrize("kind", ["zeros", "equal", "random", "big", "neg"])
def test_compare_never_raises_nor_hangs_on_garbage(tmp_path, tid, kind):
    """Slow: the heavy tasks' reference side (optimisations, simulations) runs once per Context;
    12.5 with a garbage α must not reach OpenSim."""
    r = _compare_filled(tmp_path, _CTX, tid, kind)
    assert r.status != ERROR, r.message


_CTX = Context()
