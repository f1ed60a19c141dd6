"""DDE solver (spine_ref.analysis.dde, dde23 stand-in, docs/model.md §10) against exact method-of-steps solutions,
and the D(t) metric / trend verdict (spine_ref.analysis.stability_metrics, docs/model.md §10, task 16.1)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from spine_ref.analysis.dde import solve_dde
from spine_ref.base.errors import SpineRefInputError
from spine_ref.analysis.stability_metrics import (APPROACHING, DIVERGING, INCONCLUSIVE,
                                         distance_from_equilibrium, stability_trend)
from spine_ref.analysis.tdinvest import tdinvest
from verification_tasks.references.linear_dde_exact import (linear_exact, scalar_exact,
                                                            trunk_like_delay_system,
                                                            unit_delay_decay)

pytestmark = [pytest.mark.task_16]

# Global-error allowance. The RK pair keeps each step's local error ≤ atol + rtol·|x|; on these
# stable (non-expanding) problems the global error is a modest multiple of that, plus the error
# of the order-4 dense output used for x(t − τ). Measured ratios error/(atol + rtol·max|x|) are
# ≤ 4 for RK45 on all cases below (docs/delay_analysis.md); SAFETY = 10 is the allowance.
SAFETY = 10.0


def allowed(rtol, atol, xmax):
    return SAFETY * (atol + rtol * xmax)


def lin_fun(A, B):
    A = np.atleast_2d(A)
    B = np.atleast_2d(B)
    return lambda t, x, xd: A @ x + B @ xd


# --------------------------------------------------------------------------------------------
# exact references agree with each other (so a solver check against either is meaningful)
def test_references_agree():
    tt = np.linspace(0, 5, 26)
    u = unit_delay_decay(tt)
    # 1e-13: polynomial evaluation vs 30-digit mpmath vs expm (eps·‖M‖τ with ‖M‖ ~ 1, ≤ 6 steps)
    np.testing.assert_allclose(scalar_exact(0, -1, 1, 1, tt), u, atol=1e-13)
    np.testing.assert_allclose(linear_exact([[0.0]], [[-1.0]], 1.0, tt, [1.0])[0], u, atol=1e-13)
    np.testing.assert_allclose(linear_exact([[-0.5]], [[-1.5]], 0.7, tt, [1.0])[0],
                               scalar_exact("-1/2", "-3/2", "7/10", "1", tt), atol=1e-13)
    # hand values: x(1) = 0, x(2) = −1/2, x(3) = −1/6 (ẋ = −x(t − 1), h = 1)
    np.testing.assert_allclose(unit_delay_decay([1.0, 2.0, 3.0]), [0.0, -0.5, -1 / 6],
                               atol=1e-15)




def test_block_method_of_steps_action_equals_the_full_exponential():
    """linear_exact evaluates expm(M·s)·w by its action (expm_multiply); on task 16.1's 36-state
    system (τ = 0.5, 4 s: blocks up to 360 × 360) it equals the full exponential
    scipy.linalg.expm(M·s) @ w, the stack built here again, to round-off: 1e−13 of max|x| (both
    are accurate to ~eps·‖M‖τ, ‖M‖₁·τ ≈ 30; observed 8e−16). The comparison resolves a 1e−9
    relative change of B (a near miss of the method-of-steps coupling)."""
    import scipy.linalg

    from verification_tasks.group16 import T_36, _sys36
    A, B, h = _sys36()
    n, tau = 36, 0.5

    def full(Bm, t):
        K = int(math.floor(t.max() / tau))
        M = [np.kron(np.eye(k + 2), A) for k in range(K + 1)]
        for k, Mk in enumerate(M):
            Mk[:n * (k + 1), n:] += np.kron(np.eye(k + 1), Bm)
            Mk[-n:, -n:] = 0.0                                   # ḣ = 0
        w = [np.concatenate([h, h])]
        for k in range(1, K + 1):
            e = scipy.linalg.expm(M[k - 1] * tau) @ w[k - 1]
            w.append(np.concatenate([e[:-n], h, h]))
        out = []
        for ti in t:
            k = min(int(math.floor(ti / tau)), K)
            out.append((scipy.linalg.expm(M[k] * (ti - k * tau)) @ w[k])[:n])
        return np.array(out).T

    t = T_36[::4]
    X = linear_exact(A, B, tau, t, h)
    ref = full(B, t)
    tol = 1e-13 * np.abs(ref).max()
    assert np.abs(X - ref).max() <= tol
    assert np.abs(X - full(B * (1 + 1e-9), t)).max() > tol
@pytest.mark.parametrize("a,b,tau,c,n", [("-1/2", "-3/2", "7/10", "1", 9), ("0", "-1", "1", "1", 6),
                                         ("1/3", "-2", "1/2", "-3/4", 6)])
def test_scalar_pieces_solve_the_dde_exactly(a, b, tau, c, n):
    """The method-of-steps recurrence's pieces x_k(kτ + u) = e^{au}·P_k(u, E) + q_k satisfy,
    exactly in sympy (zero after expansion, no floating point): the DDE ẋ_k(u) = a x_k(u) +
    b x_{k−1}(u) on every interval, continuity x_k(0) = x_{k−1}(τ) = E·P_{k−1}(τ, E) + q_{k−1}
    with E = e^{aτ}, and the history x_{−1} ≡ c. E is kept as a symbol: both identities hold
    for every E, so in particular for E = e^{aτ} (and the check stays a cheap polynomial
    expansion). A solution of the DDE with these properties is unique, so this checks the
    reference without trusting the recurrence's derivation."""
    import sympy as sp

    from verification_tasks.references.linear_dde_exact import scalar_pieces

    u, E, pieces = scalar_pieces(a, b, tau, c, n)
    aq, bq, tq, cq = (sp.Rational(v) for v in (a, b, tau, c))
    Ev = E if aq != 0 else sp.Integer(1)

    def x(k):
        if k < 0:
            return cq
        P, q = pieces[k]
        return sp.exp(aq * u) * P.as_expr() + q

    for k in range(n):
        xk = x(k)
        assert sp.expand(sp.diff(xk, u) - aq * xk - bq * x(k - 1)) == 0, k
        if k == 0:
            prev_end = cq
        else:
            P, q = pieces[k - 1]
            prev_end = Ev * P.as_expr().subs(u, tq) + q     # e^{aτ}·P_{k−1}(τ) + q_{k−1}
        assert sp.expand(xk.subs(u, 0) - prev_end) == 0, k


@pytest.mark.slow
def test_scalar_exact_vs_symbolic_integration():
    """The recurrence against sympy's symbolic integration of the method of steps
    x_k(t) = e^{a(t − kτ)} x_{k−1}(kτ) + ∫_{kτ}^{t} e^{a(t − s)} b x_{k−1}(s − τ) ds (the form
    scalar_exact used before issue 10; ≈ 8 s). Both are exact, both evaluated with 30 digits:
    agreement to 1e−15 (the final float rounding)."""
    import mpmath
    import sympy as sp

    a, b, tau, c = (sp.Rational(v) for v in ("-1/2", "-3/2", "7/10", "1"))
    t, s = sp.symbols("t s", real=True)
    tt = np.linspace(0, 6, 61)
    prev, x_start, fns = c, c, []
    for k in range(9):
        tk = k * tau
        xk = sp.expand(sp.exp(a * (t - tk)) * x_start
                       + sp.integrate(sp.exp(a * (t - s)) * b * sp.sympify(prev).subs(t, s - tau),
                                      (s, tk, t)))
        fns.append(sp.lambdify(t, xk, modules="mpmath"))
        x_start, prev = xk.subs(t, tk + tau), xk
    with mpmath.workdps(30):
        ref = [float(c) if ti <= 0 else float(fns[min(int(ti // 0.7), 8)](mpmath.mpf(ti)))
               for ti in tt]
    np.testing.assert_allclose(scalar_exact("-1/2", "-3/2", "7/10", "1", tt), ref, rtol=0,
                               atol=1e-15)


# --------------------------------------------------------------------------------------------
# solver vs exact
@pytest.mark.parametrize("rtol,atol", [(1e-3, 1e-6), (1e-6, 1e-9), (1e-9, 1e-12)])
def test_unit_delay_decay(rtol, atol):
    r = solve_dde(lambda t, x, xd: -xd, (0.0, 10.0), [1.0], 1.0, rtol=rtol, atol=atol)
    assert r.status == "ok"
    tt = np.linspace(0, 10, 1001)
    err = np.max(np.abs(r.sol(tt)[0] - unit_delay_decay(tt)))
    assert err <= allowed(rtol, atol, 1.0)


@pytest.mark.parametrize("rtol,atol", [pytest.param(1e-3, 1e-6, marks=pytest.mark.slow), (1e-6, 1e-9),
                                       (1e-9, 1e-12)])
def test_scalar_sympy_exact(rtol, atol):
    a, b, tau = -0.5, -1.5, 0.7
    tt = np.linspace(0, 6, 61)
    ref = scalar_exact("-1/2", "-3/2", "7/10", "1", tt)
    r = solve_dde(lin_fun(a, b), (0.0, 6.0), [1.0], tau, rtol=rtol, atol=atol)
    assert r.status == "ok"
    assert np.max(np.abs(r.sol(tt)[0] - ref)) <= allowed(rtol, atol, 1.0)


@pytest.fixture(scope="module")
def system36():
    rng = np.random.default_rng(5)
    n = 36
    A = -np.eye(n) + 0.3 * rng.standard_normal((n, n)) / np.sqrt(n)
    B = 0.5 * rng.standard_normal((n, 6)) @ rng.standard_normal((6, n)) / n
    h = rng.standard_normal(n)
    tt = np.linspace(0, 4, 41)
    return A, B, h, tt, linear_exact(A, B, 0.5, tt, h)


@pytest.mark.parametrize("method", ["RK45", "RK23", "DOP853"])
def test_36_state_linear_system(system36, method):
    A, B, h, tt, X = system36
    rtol, atol = 1e-3, 1e-6
    r = solve_dde(lin_fun(A, B), (0.0, 4.0), h, 0.5, rtol=rtol, atol=atol, method=method)
    assert r.status == "ok" and r.y.shape == (36, r.t.size)
    # RK23's dense output is order 3: its measured ratio is 0.16, still inside SAFETY
    assert np.max(np.abs(r.sol(tt) - X)) <= allowed(rtol, atol, np.abs(X).max())


def test_tighter_tolerance_reduces_error(system36):
    A, B, h, tt, X = system36
    errs = []
    for rtol in (1e-3, 1e-6, 1e-9):
        r = solve_dde(lin_fun(A, B), (0.0, 4.0), h, 0.5, rtol=rtol, atol=rtol * 1e-3)
        errs.append(np.max(np.abs(r.sol(tt) - X)))
    # 1000× tighter tolerances: demand at least 100× smaller error each time (RK45, order 5)
    assert errs[1] < errs[0] / 100 and errs[2] < errs[1] / 100


def test_default_tolerances_are_dde23s():
    import inspect

    sig = inspect.signature(solve_dde)
    assert sig.parameters["rtol"].default == 1e-3 and sig.parameters["atol"].default == 1e-6


def test_initial_jump_y0():
    # history 0, x(0) = 1: x = 1 on [0, 1], then x(t) = u(t − 1) with u the unit-history solution
    r = solve_dde(lambda t, x, xd: -xd, (0.0, 6.0), [0.0], 1.0, y0=[1.0], rtol=1e-8, atol=1e-11)
    tt = np.linspace(0, 6, 121)
    ref = np.where(tt <= 1, 1.0, unit_delay_decay(tt - 1))
    assert np.max(np.abs(r.sol(tt)[0] - ref)) <= allowed(1e-8, 1e-11, 1.0)
    np.testing.assert_allclose(linear_exact([[0.0]], [[-1.0]], 1.0, tt, [0.0], y0=[1.0])[0], ref,
                               atol=1e-13)
    assert r.sol(-0.5)[0] == 0.0 and r.sol(0.0)[0] == 1.0


def test_callable_history_consistent_solution():
    # x = cos t solves ẋ = −x(t − π/2) with history cos: no breakpoint jumps at all
    r = solve_dde(lambda t, x, xd: -xd, (0.0, 10.0), lambda t: np.array([math.cos(t)]),
                  math.pi / 2, rtol=1e-8, atol=1e-11)
    tt = np.linspace(-1, 10, 111)
    assert np.max(np.abs(r.sol(tt)[0] - np.cos(tt))) <= allowed(1e-8, 1e-11, 1.0)


@pytest.mark.parametrize("tau", [1e-3, 2e-4])
def test_small_delay(tau):
    # τ far below the natural step (≈ 0.05 s for rtol 1e-3): steps are capped at τ
    a, b, T = -0.5, -1.5, 0.02
    tt = np.linspace(0, T, 41)
    ref = linear_exact([[a]], [[b]], tau, tt, [1.0])[0]
    r = solve_dde(lin_fun(a, b), (0.0, T), [1.0], tau)
    assert r.status == "ok"
    assert np.max(np.diff(r.t)) <= tau * (1 + 1e-12)
    assert np.max(np.abs(r.sol(tt)[0] - ref)) <= allowed(1e-3, 1e-6, 1.0)


def test_breakpoints_are_step_points():
    r = solve_dde(lambda t, x, xd: -xd, (0.0, 10.0), [1.0], 1.0)
    for bp in r.breakpoints:
        assert np.min(np.abs(r.t - bp)) == 0.0
    assert list(r.breakpoints) == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]  # RK45: order + 1 restarts


def test_t_eval():
    r = solve_dde(lambda t, x, xd: -xd, (0.0, 3.0), [1.0], 1.0, t_eval=np.linspace(0, 3, 7))
    np.testing.assert_allclose(r.t, np.linspace(0, 3, 7))
    assert r.y.shape == (1, 7)


# --------------------------------------------------------------------------------------------
# divergence and failures are statuses
def test_diverging_is_a_status():
    r = solve_dde(lin_fun(1.0, 2.0), (0.0, 100.0), [1.0], 0.1, blowup_norm=1e6)
    assert r.status == "diverged" and "blowup_norm" in r.message
    assert r.t_end < 100.0 and np.max(np.abs(r.y[:, -1])) > 1e6


def test_non_finite_is_a_status():
    def f(t, x, xd):
        return np.array([np.inf]) if t > 0.3 else -xd
    r = solve_dde(f, (0.0, 2.0), [1.0], 0.5)
    assert r.status in ("diverged", "failed")
    assert r.t_end < 2.0


@pytest.mark.parametrize("kw,name", [
    (dict(tau=0.0), "tau"), (dict(tau=-1.0), "tau"), (dict(t_span=(1.0, 0.0)), "t_span"),
    (dict(method="nope"), "method"), (dict(y0=[1.0, 2.0]), "y0"),
])
def test_bad_input(kw, name):
    args = dict(fun=lambda t, x, xd: -xd, t_span=(0.0, 1.0), history=[1.0], tau=0.5)
    args.update(kw)
    with pytest.raises(SpineRefInputError, match=f"'{name}'"):
        solve_dde(**args)


# --------------------------------------------------------------------------------------------
# D(t)
def test_distance_thesis_formula_by_hand():
    t = np.array([0.0, 1.0, 2.0])
    X = np.zeros((4, 3))
    X[0] = [1.0, 2.0, 3.0]     # deviation from x̄0 = 1: [0, 1, 2], time mean 1
    X[2] = [0.0, 0.0, 4.0]     # deviation [0, 0, 4], time mean (0 + 0)/2·1 + (0 + 4)/2·1 / 2 = 1
    x_bar = np.array([1.0, 0.0, 0.0, 0.0])
    D = distance_from_equilibrium(t, X, x_bar)     # rows 1, 3 identically zero: left out
    np.testing.assert_allclose(D, np.sqrt(np.array([0, 1, 2]) ** 2 + np.array([0, 0, 4]) ** 2),
                               rtol=1e-15)
    Ds = distance_from_equilibrium(t, X, x_bar, average="samples")   # means 1 and 4/3
    np.testing.assert_allclose(Ds, np.sqrt(np.array([0, 1, 2]) ** 2
                                           + (np.array([0, 0, 4]) * 0.75) ** 2), rtol=1e-15)


def test_distance_robust_uses_rms_for_zero_mean():
    t = np.linspace(0, 10, 2001)
    osc = np.exp(-0.3 * t) * np.sin(2 * np.pi * t)      # mean ≈ 0.0076, rms ≈ 0.4
    off = 1.0 + 0.1 * np.sin(t)                         # mean ≈ 1.0
    X = np.vstack([osc, off])
    D_th, s_th = distance_from_equilibrium(t, X, [0, 0], return_scales=True)
    D_rb, s_rb = distance_from_equilibrium(t, X, [0, 0], variant="robust", return_scales=True)
    rms = np.sqrt(np.trapezoid(osc ** 2, t) / 10)
    assert s_rb[0] == pytest.approx(rms, rel=1e-12)      # |mean|/rms < 0.1 → rms used
    assert s_rb[1] == pytest.approx(s_th[1], rel=1e-15)  # mean used where it is large
    assert s_th[0] < 0.1 * s_rb[0]                      # the thesis form amplifies the oscillation
    assert np.max(D_th) > 5 * np.max(D_rb)


def test_distance_shapes_checked():
    with pytest.raises(SpineRefInputError, match="'X'"):
        distance_from_equilibrium(np.arange(3.0), np.zeros((36, 4)), np.zeros(36))
    with pytest.raises(SpineRefInputError, match="'x_bar'"):
        distance_from_equilibrium(np.arange(3.0), np.zeros((36, 3)), np.zeros(18))


# --------------------------------------------------------------------------------------------
# trend verdicts on synthetic signals
T = np.linspace(0, 5, 2001)


@pytest.mark.parametrize("D,verdict", [
    (np.exp(-0.5 * T) * np.abs(np.cos(3 * T)) + 1e-3, APPROACHING),
    (np.exp(-0.5 * T) * (1.2 + np.cos(7 * T)), APPROACHING),
    (np.exp(0.3 * T) * np.abs(np.sin(3 * T + 0.2)), DIVERGING),
    (np.exp(0.1 * T) * (1.1 + np.sin(9 * T)), DIVERGING),      # ×1.57 over the envelope span
    (np.exp(-0.02 * T) * (1.1 + np.sin(9 * T)), INCONCLUSIVE),  # ×0.91: below the 20 % rule
    (np.abs(np.cos(3 * T)) + 0.01, INCONCLUSIVE),
    (1.0 + 0.01 * T, INCONCLUSIVE),
])
def test_trend_verdicts(D, verdict):
    v = stability_trend(T, D)
    assert v.verdict == verdict, v.message


def test_trend_slope_recovers_envelope_rate():
    v = stability_trend(T, np.exp(-0.5 * T) * np.abs(np.cos(6 * T)))
    # window maxima sit within half a period (π/6 s) of the window end, so the fitted slope
    # matches −0.5 1/s to a few %
    assert v.slope == pytest.approx(-0.5, rel=0.05) and v.r2 > 0.99


def test_trend_non_finite_is_diverging():
    D = np.exp(T)
    D[-10:] = np.inf
    assert stability_trend(T, D).verdict == DIVERGING


# --------------------------------------------------------------------------------------------
# margin → simulation → D(t): the generic pipeline of tasks 15.1/16.1 on a linear system
def _trunk_like_system():
    return trunk_like_delay_system()


@pytest.mark.parametrize("variant", ["thesis", "robust"])
@pytest.mark.parametrize("factor,verdict", [(0.5, APPROACHING),
                                            pytest.param(1.25, DIVERGING, marks=pytest.mark.slow)])
def test_linear_pipeline_verdicts(factor, verdict, variant):
    """Margin → simulate at factor·τm → D(t) → verdict, on the seeded trunk-like 36-state system.

    20 s, not the thesis's 5 s: this system's slowest modes decay at only ≈ 0.22 1/s at 0.5·τm
    and the unstable mode at 1.25·τm grows at ≈ 0.11 1/s while ~30 stable modes redistribute
    energy among the components; over 5 s D(t) is not monotone either way (measured, see
    docs/delay_analysis.md). Windows of 2.5 s (≈ the 2.7 s period); the first 3 windows
    (7.5 s of transient) are left out of the fit."""
    Ji, Jd = _trunk_like_system()
    res = tdinvest(Ji, Jd)
    x_bar = np.zeros(36)
    x0 = np.zeros(36)
    x0[0] = math.radians(0.01)          # 0.01° disturbance of body 0 (docs/model.md §10)
    r = solve_dde(lin_fun(Ji, Jd), (0.0, 20.0), x_bar, factor * res.tau_m, y0=x0)
    assert r.status == "ok"
    D = distance_from_equilibrium(r.t, r.y, x_bar, variant=variant)
    v = stability_trend(r.t, D, n_windows=8, skip_first=3)
    assert v.verdict == verdict, v.message
    if factor > 1:
        # coarse: the fitted growth rate follows the rightmost root (0.106 1/s, pseudospectral);
        # measured 0.104 (thesis) and 0.071 (robust) — a wrong sign or a wild slope fails
        from verification_tasks.references.pseudospectral import spectral_abscissa
        alpha = spectral_abscissa(Ji, Jd, factor * res.tau_m, N=24)
        assert v.slope == pytest.approx(alpha, rel=0.5)


def test_rhs_refusing_the_state_is_an_outcome_not_a_crash():
    """A right-hand side that raises (as the trunk does when a posture reaches the gimbal
    singularity) ends the run with a status and the solution so far."""
    def fun(t, x, xd):
        if x[0] > 2.0:
            raise ValueError("posture outside the model")
        return x.copy()  # x = e^t: reaches 2 at t = ln 2

    r = solve_dde(fun, (0.0, 5.0), [1.0], 0.5)
    assert r.status == "diverged" and "posture outside the model" in r.message
    assert 0.5 < r.t_end < 1.0  # stopped near ln 2 ≈ 0.69, with the accepted steps kept
