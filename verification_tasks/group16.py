"""Group 16 — nonlinear verification (task 16.1; spinedyn.mlx with dde23 — docs/model.md §10).

Generic, model-independent part (this file, done):
  * the DDE solver (spine_ref.analysis.dde.solve_dde, dde23 defaults RelTol 1e−3 / AbsTol 1e−6) against
    exact method-of-steps solutions: ẋ = −x(t − 1) with unit history (piecewise polynomials), a
    scalar ẋ = a x + b x(t − τ) by the method of steps in exact rational arithmetic (sympy Poly
    over ℚ[e^{aτ}]; until issue 10 by sympy's symbolic integrate, which gives the same floats and
    is kept as a slow test), and a 36-state linear system by the
    block-expm form of the method of steps (verification_tasks/references/linear_dde_exact.py);
  * D(t) of docs/model.md §10 on a linear 36-state trunk-like system at 0.5·τm and 1.25·τm,
    sampled on input grids, against the D of an independent RK4 method-of-steps solution
    (:func:`rk4_linear_dde`) on the same grid, with the bound of the stated tolerances 1e−8 /
    1e−12 (at dde23's, D — divided by time means of 1e−10 — is not determined); its envelope
    slope within the propagated band. The accurate D falls at both factors (at 1.25·τm the state
    norm grows but D, normalised by tiny means, falls: issue 25).

Model part (``model_outputs_16_1`` / ``model_checks_16_1``): the nonlinear trunk model (normal
lordosis, 200 N) for 5 s after a 0.01° disturbance of body 0 at 0.5/0.75/0.99/1.0·τm (D falls) and
1.25·τm, where the model does NOT reproduce "D grows" over 5 s — the check says so and shows it is
what the linear delay system does (the unstable root's mode starts tiny); 30 s runs measure the
growth rate against the pseudospectral root. And the small-perturbation nonlinear response against
the linear DDE with accurate (central4) Jacobians.
"""
from __future__ import annotations

import math

import numpy as np

from spine_ref.analysis.dde import solve_dde
from spine_ref.analysis.jacobians import jacobian_pieces
from spine_ref.pipeline.spine_main import Scenario
from spine_ref.pipeline.spinedyn import spinedyn
from spine_ref.analysis.stability_metrics import distance_from_equilibrium, stability_trend
from spine_ref.analysis.tdinvest import tdinvest
from verification_tasks.references.linear_dde_exact import (linear_exact, scalar_exact,
                                                            trunk_like_delay_system,
                                                            unit_delay_decay)
from verification_tasks.references.pseudospectral import rightmost_roots

from .group15 import (PS_N, SANE_MIN_TAU_S, THESIS_CASE, THESIS_LOAD, thesis_problem, xbar_check)
from .inputs import GOLDEN_DIR
from .registry import check, check_bool, compare, task

# Global error allowance for the solver: 10 × (atol + rtol·max|x|). Each RK step keeps its local
# error below atol + rtol·|x|; on these stable problems the accumulated error measured ≤ 4× that
# (docs/delay_analysis.md), 10× is the stated safety factor.
SAFETY = 10.0
T_UNIT = np.linspace(0, 10, 201)
T_SCAL = np.linspace(0, 6, 61)
T_36 = np.linspace(0, 4, 41)


def _sys36():
    rng = np.random.default_rng(5)
    n = 36
    A = -np.eye(n) + 0.3 * rng.standard_normal((n, n)) / np.sqrt(n)
    B = 0.5 * rng.standard_normal((n, 6)) @ rng.standard_normal((6, n)) / n
    return A, B, rng.standard_normal(n)


#: the pipeline's stated solver tolerances (inputs pipeline_rtol, pipeline_atol). Not dde23's
#: defaults: D divides each state by its time mean, and here the means are as small as 2e−10
#: (0.5·τm) and 1e−9 (1.25·τm) against states of 1.7e−4, so at RelTol 1e−3 / AbsTol 1e−6 the
#: solution's error (≈ 1e−6 absolute, measured) changes D by 34 % (0.5·τm) and 93 % (1.25·τm)
#: against an accurate solution (issue 25, measured with rk4_linear_dde) and D, its slope and its
#: trend are not determined by the run. At 1e−8 / 1e−12 the D bound is meaningful.
PIPE_RTOL, PIPE_ATOL = 1e-8, 1e-12
PIPE_T_END = 20.0
#: the trend rule of the pipeline's slope (docs/model.md §10; stability_trend's windows)
PIPE_WINDOWS, PIPE_SKIP = 8, 3


def _golden_16_1() -> dict:
    """golden/task_16_1.npz (read once): the source of the time grids the inputs give."""
    if "g" not in _GOLDEN_CACHE:
        with np.load(GOLDEN_DIR / "task_16_1.npz") as z:
            _GOLDEN_CACHE["g"] = {k: z[k] for k in z.files}
    return _GOLDEN_CACHE["g"]


_GOLDEN_CACHE: dict = {}


def pipeline_grid(factor) -> np.ndarray:
    """The time grid (s) of the pipeline run at ``factor``·τm on which D is sampled: the accepted
    step times of the golden run (golden/task_16_1.npz ``pipeline_<f>_t``; 506 and 203 points on
    [0, 20] s). It is an input (``pipeline_<f>_t_grid``): any implementation samples its own
    solution on it, so the array lengths are the schema's whatever its solver's steps."""
    return np.asarray(_golden_16_1()[f"pipeline_{factor}_t"], dtype=float)


def rk4_linear_dde(Ji, Jd, tau, t_end, x0, M=32):
    """Reference solution of ẋ = Ji x + Jd x(t − τ), zero history, x(0) = x0 (a jump at 0):
    classical RK4 with the step h = τ/M, so the grid contains every breakpoint kτ and no step
    straddles one; the delayed values at a step's midpoint by the cubic Hermite interpolant of
    the stored values and one-sided slopes (right slope at the start, left slope at the end of
    each stored step: the slope jumps at t = τ). Fourth order: against the block-expm method of
    steps on the 36-state system (τ = 0.5, 4 s) the error is 1.8e−7, 1.1e−8, 6.9e−10, 4.3e−11 of
    max|x| = 2.17 at M = 8, 16, 32, 64 (tests/test_oracle_issue25.py: M = 8, 16). Not spine_ref's solver.
    Returns (t grid, X, right slopes, left slopes)."""
    h = tau / M
    n = len(x0)
    N = int(math.ceil(t_end / h - 1e-9))
    X = np.zeros((n, N + 1))
    FR = np.zeros((n, N + 1))
    FL = np.zeros((n, N + 1))
    X[:, 0] = x0
    z = np.zeros(n)
    for j in range(N):
        k = j - M
        if k < 0:
            a = m = b = z
        else:
            a, b = X[:, k], X[:, k + 1]
            m = 0.5 * (a + b) + h / 8 * (FR[:, k] - FL[:, k + 1])
        x = X[:, j]
        k1 = Ji @ x + Jd @ a
        FR[:, j] = k1
        k2 = Ji @ (x + 0.5 * h * k1) + Jd @ m
        k3 = Ji @ (x + 0.5 * h * k2) + Jd @ m
        k4 = Ji @ (x + h * k3) + Jd @ b
        X[:, j + 1] = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        FL[:, j + 1] = Ji @ X[:, j + 1] + Jd @ b
    return h * np.arange(N + 1), X, FR, FL


def hermite_at(tg, X, FR, FL, t):
    """The cubic Hermite interpolant of :func:`rk4_linear_dde`'s grid at times ``t`` (O(h⁴))."""
    h = tg[1] - tg[0]
    t = np.asarray(t, dtype=float)
    j = np.clip(np.floor(t / h).astype(int), 0, len(tg) - 2)
    s = (t - tg[j]) / h
    return (X[:, j] * (2 * s**3 - 3 * s**2 + 1) + h * FR[:, j] * (s**3 - 2 * s**2 + s)
            + X[:, j + 1] * (-2 * s**3 + 3 * s**2) + h * FL[:, j + 1] * (s**3 - s**2))


def d_formula(t, dev):
    """D(t) of docs/model.md §10 written out: per state the time mean m_i of the deviation by the
    trapezoid rule on the grid ``t``, D = sqrt(Σ_i (dev_i/|m_i|)²) over the states that move.
    Returns (D, m)."""
    w = np.diff(t)
    mean = (0.5 * (dev[:, 1:] + dev[:, :-1]) * w).sum(axis=1) / (t[-1] - t[0])
    keep = np.any(dev != 0, axis=1) & (mean != 0)
    return np.sqrt(np.sum((dev[keep] / np.abs(mean[keep])[:, None]) ** 2, axis=0)), mean


def d_bound(dev, mean, e):
    """First-order bound of |δD| per sample when every state is in error by at most ``e``
    (so is its time mean): δu_i = δdev_i/|m_i| + dev_i·δm_i/m_i², |δD| ≤ ‖δu‖₂ ≤
    e·sqrt(Σ_i (1/|m_i| + |dev_i|/m_i²)²)."""
    keep = np.any(dev != 0, axis=1) & (mean != 0)
    m = np.abs(mean[keep])[:, None]
    return e * np.sqrt(np.sum((1.0 / m + np.abs(dev[keep]) / m**2) ** 2, axis=0))


def envelope_fit(t, D, b, n_windows=PIPE_WINDOWS, skip_first=PIPE_SKIP):
    """(slope, band, points): docs/model.md §10's envelope of D — the largest D of each of
    ``n_windows`` equal time windows at its time, the first ``skip_first`` left out — fitted by
    least squares in log D; band = first-order move of the slope when every D_i may change by
    b_i: Σ_i |(t_i − t̄)/Σ(t − t̄)²|·b_i/D_i (written out here, not stability_trend)."""
    t, D, b = (np.asarray(v, float) for v in (t, D, b))
    edges = np.linspace(t[0], t[-1], n_windows + 1)
    w = np.minimum(np.searchsorted(edges, t, side="right") - 1, n_windows - 1)
    ti, Di, bi = [], [], []
    for k in range(skip_first, n_windows):
        idx = np.flatnonzero(w == k)
        if idx.size == 0:
            continue
        j = idx[np.argmax(D[idx])]
        ti.append(t[j]), Di.append(D[j]), bi.append(b[j])
    ti, Di, bi = np.array(ti), np.array(Di), np.array(bi)
    if ti.size < 2 or not np.all(Di > 0):
        return math.nan, math.inf, ti
    c = ti - ti.mean()
    wts = c / float(c @ c)
    slope = float(wts @ np.log(Di))
    return slope, float(np.abs(wts) @ (bi / Di)), ti


def _pipeline_system(ctx, factor):
    """(Ji, Jd, delay factor·τm, x(0)) of the pipeline system: the 36-state trunk-like system,
    its delay margin (memoised with 15.1's) and the 0.01° disturbance of θ_1."""
    Ji, Jd = trunk_like_delay_system()
    tm = ctx.memo(("15.1", "tdinvest36"), lambda: tdinvest(Ji, Jd)).tau_m
    x0 = np.zeros(36)
    x0[0] = math.radians(0.01)
    return Ji, Jd, factor * tm, x0


def pipeline_reference(ctx, factor):
    """(tg, X, FR, FL) of the pipeline system at factor·τm by :func:`rk4_linear_dde` (memoised)."""
    def run():
        Ji, Jd, tau, x0 = _pipeline_system(ctx, factor)
        return rk4_linear_dde(Ji, Jd, tau, PIPE_T_END, x0)
    return ctx.memo(("16.1", "pipeline_reference", factor), run)


def _pipeline(ctx, factor):
    def run():
        Ji, Jd, tau, x0 = _pipeline_system(ctx, factor)
        return solve_dde(lambda t, x, xd: Ji @ x + Jd @ xd, (0.0, PIPE_T_END), np.zeros(36),
                         tau, y0=x0, rtol=PIPE_RTOL, atol=PIPE_ATOL)
    return ctx.memo(("16.1", "pipeline", factor), run)


# ---- the trunk model --------------------------------------------------------------------------
FACTORS = (0.5, 0.75, 0.99, 1.0, 1.25)
T_LONG = 30.0     # s: at 1.25·τm the unstable root's mode starts at ~1e−5 of the disturbance and
                  # dominates only after ~25 s (measured), so the growth is fitted on [25, 30] s
LIN_T = 1.0       # s of the linear-vs-nonlinear comparison
#: solver tolerances of the 1 s linear-vs-nonlinear runs: their error ≲ 10·RelTol = 1e−5 of the
#: response per run (SAFETY), three runs 3e−5 — inside the odd part's 1e−4; AbsTol 1e−10 rad is
#: 1e−6 of the 0.01° (1.7e−4 rad) response
LIN_RTOL, LIN_ATOL = 1e-6, 1e-10


DT_OUT = 0.005    # s: spinedyn's output grid (t_eval = linspace(0, t_end, t_end/0.005 + 1)); D(t),
                  # its trend and the growth fit are taken on it (docs/model.md §10)


def pinned_16_1(ctx) -> dict:
    """What the trunk runs of 16.1 are pinned to, for every implementation (inputs
    ``alpha``, ``tau_m_s``, ``omega_c_rad_s``): the thesis optimum α* of golden/task_12_2.npz and
    its delay margin τm, ω_c of golden/task_15_1.npz (``model_tau_m[0]``, ``model_omega_c[0]``).
    The optimum is not unique (issue 7) and τm moves with a Jacobian's round-off (issue 25): a
    simulation at a candidate's own α and τm would be a simulation of another DDE. α* is a member
    of the optimal set (tests/test_oracle_report_golden.py); the growing mode at 1.25·τm is
    lateral and the 0.01° disturbance is sagittal (θ_1), so it is excited only through the
    left/right asymmetry of THIS α* (``asymmetry``: max |α_R − α_L| over the mirrored pairs) — why
    α* is pinned. Ji, Jd: the reference's forward-difference parts at α* (docs/model.md §8)."""
    def build():
        with np.load(GOLDEN_DIR / "task_12_2.npz") as z:
            a = np.asarray(z[f"alpha_{THESIS_CASE}_{THESIS_LOAD:g}N"], dtype=float)
        with np.load(GOLDEN_DIR / "task_15_1.npz") as z:
            tau, om = float(z["model_tau_m"][0]), float(z["model_omega_c"][0])
        problem = thesis_problem(ctx)[0]
        Ji, Jd = problem.jacobian_parts(a)
        names = list(ctx.thesis_model(THESIS_CASE, THESIS_LOAD).names)
        pairs = [(i, names.index("L" + n[1:])) for i, n in enumerate(names)
                 if n.startswith("R") and ("L" + n[1:]) in names]
        asym = max((abs(a[i] - a[j]) for i, j in pairs), default=math.nan)
        return {"alpha": a, "tau_m": tau, "omega_c": om, "Ji": Ji, "Jd": Jd,
                "asymmetry": float(asym), "n_pairs": len(pairs)}
    return ctx.memo(("16.1", "pinned"), build)


def pinned_sane(ctx) -> tuple[bool, str]:
    """(ok, reason): the pinned τm is finite and ≥ 10 ms (group15.SANE_MIN_TAU_S)."""
    tm = pinned_16_1(ctx)["tau_m"]
    if not (math.isfinite(tm) and tm >= SANE_MIN_TAU_S):
        return False, f"pinned τm = {tm!r} s not finite or below {SANE_MIN_TAU_S:g} s"
    return True, f"pinned τm = {tm:.6g} s, ω_c = {pinned_16_1(ctx)['omega_c']:.4g} rad/s"


def pinned_sim(ctx, factor, **scenario):
    """spinedyn at the pinned α* and factor·(pinned τm), Scenario defaults otherwise (memoised)."""
    def run():
        p = pinned_16_1(ctx)
        sc = Scenario(case=THESIS_CASE, load_N=THESIS_LOAD, **scenario)
        return spinedyn(ctx.thesis_model(THESIS_CASE, THESIS_LOAD), p["alpha"], sc,
                        factor * p["tau_m"], Ji=p["Ji"])
    return ctx.memo(("16.1", "pinned_sim", float(factor), tuple(sorted(scenario.items()))), run)


def _mode_growth(t, X, xbar, t0):
    """Least-squares slope of log‖x − x̄‖₂ for t ≥ t0 (1/s)."""
    k = t >= t0
    nrm = np.sqrt(np.sum((X[:, k] - xbar[:, None]) ** 2, axis=0))
    return float(np.polyfit(t[k], np.log(nrm), 1)[0])


def _linear_dde(Ji, Jd, xbar, tau, deg, t_end, te, rtol=LIN_RTOL, atol=LIN_ATOL):
    """ẋ = Ji(x − x̄) + Jd(x(t − τ) − x̄), history x̄, x(0) = x̄ + deg° on body 0 (as spinedyn)."""
    x0 = xbar.copy()
    x0[0] += math.radians(deg)
    return solve_dde(lambda t, x, xd: Ji @ (x - xbar) + Jd @ (xd - xbar), (0.0, t_end), xbar, tau,
                     y0=x0, method="Radau", jac=Ji, rtol=rtol, atol=atol, t_eval=te)


def _accurate_parts(ctx, xbar):
    def run():
        sc = Scenario()
        p = jacobian_pieces(ctx.thesis_model(THESIS_CASE, THESIS_LOAD), q=sc.q, b=sc.b,
                            Gp=sc.Gp, Gd=sc.Gd, method="central4", x_ref=xbar)
        a = pinned_16_1(ctx)["alpha"]
        return (p.J0 + np.tensordot(a, p.Ja, axes=([-1], [0])),
                p.Jd0 + np.tensordot(a, p.Jda, axes=([-1], [0])))
    return ctx.memo(("16.1", "central4 parts"), run)


def model_outputs_16_1(ctx) -> dict[str, np.ndarray]:
    """Candidate side (spinedyn, nonlinear): D(t) verdicts and slopes at FACTORS·τm (5 s, Scenario
    defaults: dde23 tolerances, no activation clipping); 30 s runs at 1.25·τm with and without
    clipping (late growth rate of ‖x − x̄‖); 1 s runs without clipping at ±0.01° and 0° for the
    linear comparison (RelTol 1e−6, AbsTol 1e−10) — the undisturbed one starts at the delayed
    equilibrium, so its first column is x̄. Nothing is simulated on a τm that fails the sanity
    check (group15): then no model outputs."""
    out = {}
    if not pinned_sane(ctx)[0]:
        return out
    for f in FACTORS:
        ctx.progress(f"16.1: nonlinear simulation at {f}·τm")
        r = pinned_sim(ctx, f)
        out[f"verdict_{f}"] = np.array([{"approaching equilibrium": -1.0, "diverging": 1.0}
                                        .get(r.trend.verdict, 0.0)])
        out[f"slope_{f}"] = np.array([r.trend.slope])
        out[f"slope_robust_{f}"] = np.array([r.trend_robust.slope])
    for clip in (False, True):
        r = pinned_sim(ctx, 1.25, t_end=T_LONG, clip_activation=clip)
        out[f"growth_125_clip{int(clip)}"] = np.array(
            [_mode_growth(r.t, r.X, r.x_bar, T_LONG - 5.0) if r.status == "ok" else math.nan])
    te = np.linspace(0.0, LIN_T, 201)
    for deg in (0.0, 0.01, -0.01):
        r = ctx.memo(("16.1", "lin-vs-nl", deg), lambda deg=deg: _nl_small(ctx, deg, te))
        out[f"nl_{deg}"] = r.X
    return out


def _nl_small(ctx, deg, te):
    p = pinned_16_1(ctx)
    sc = Scenario(t_end=LIN_T, clip_activation=False, rtol=LIN_RTOL, atol=LIN_ATOL,
                  disturbance_deg=deg)
    return spinedyn(ctx.thesis_model(THESIS_CASE, THESIS_LOAD), p["alpha"], sc,
                    0.99 * p["tau_m"], Ji=p["Ji"], t_eval=te)


def model_checks_16_1(ctx, out: dict) -> list:
    """Reference side: the thesis's verdicts (D falls below τm, grows above); growth rates against
    the pseudospectral rightmost root (no simulation involved); the nonlinear response against
    the linear delay system simulated from the same initial condition."""
    res = []
    sane, why = pinned_sane(ctx)
    res.append(check_bool("trunk: the pinned delay margin (inputs tau_m_s) is finite and ≥ 10 ms",
                          sane, detail=why))
    if not sane:
        return res
    # the response below is x(δ) − x(0), which cancels an offset of x̄: x̄ is checked on its own —
    # the candidate's x̄ is the first state of its undisturbed run (disturbance 0°, t = 0)
    n0 = np.asarray(out.get("nl_0.0", np.full((36, 1), np.nan)), float)
    pin = pinned_16_1(ctx)
    res.append(xbar_check(ctx, THESIS_CASE, THESIS_LOAD,
                          n0[:, 0] if n0.ndim == 2 and n0.shape[0] == 36 else np.full(36, np.nan),
                          alpha=pin["alpha"]))
    Ji, Jd, tm = pin["Ji"], pin["Jd"], pin["tau_m"]
    for f in (0.5, 0.75, 0.99, 1.0):
        r = pinned_sim(ctx, f)
        res.append(check_bool(f"trunk at {f}·τm (5 s): D(t) approaching equilibrium (thesis)",
                              bool(out[f"verdict_{f}"][0] == -1.0),
                              detail=f"{r.trend.message}; robust-D slope "
                                     f"{float(out[f'slope_robust_{f}'][0]):.3g} 1/s"))
    # 1.25·τm: the thesis says D grows. Say what the model does.
    s125 = rightmost_roots(Ji, Jd, 1.25 * tm, N=PS_N, k=3, refine=True)[0]
    r = pinned_sim(ctx, 1.25)
    xbar = r.x_bar
    te5 = r.t
    lin5 = _linear_dde(Ji, Jd, xbar, 1.25 * tm, 0.01, 5.0, te5, rtol=1e-3, atol=1e-6)
    Dl = distance_from_equilibrium(lin5.t, lin5.y, xbar)
    vl = stability_trend(lin5.t, Dl).verdict
    vn = r.trend.verdict
    res.append(check_bool(
        "trunk at 1.25·τm, thesis's 5 s: D does NOT grow (thesis: grows) — checked to be what the "
        "linear delay system itself does over 5 s", vn == vl,
        detail=f"nonlinear 5 s verdict '{vn}' ({r.trend.message}); linear DDE 5 s verdict '{vl}'. "
               f"Rightmost root s = {s125.real:.4g} 1/s (pseudospectral, real): unstable, but its mode "
               f"starts at ~1e−5 of the 0.01° disturbance, so over 5 s it grows ×{math.exp(5 * s125.real):.3g} "
               f"while the excited modes decay; it dominates only after ~25 s"))
    g0 = float(out["growth_125_clip0"][0])
    lin30 = _linear_dde(Ji, Jd, xbar, 1.25 * tm, 0.01, T_LONG, np.linspace(0, T_LONG, 601),
                        rtol=1e-3, atol=1e-6)
    gl = _mode_growth(lin30.t, lin30.y, xbar, T_LONG - 5.0)
    res.append(growth_check(g0, s125.real, gl, pin))
    g1 = float(out["growth_125_clip1"][0])
    res.append(check_bool(
        "trunk at 1.25·τm, 30 s with activation clipping (clip_activation=True): ‖x − x̄‖ grows late "
        "(thesis: unstable above τm) — at a rate that is NOT the linear one", bool(g1 > 0),
        detail=f"late growth {g1:.4g} 1/s vs linear root {s125.real:.4g} 1/s: 6 muscles sit at α0 = 1, "
               f"so clipping makes their stretch reflex one-sided and the linear (Ji, Jd) does not "
               f"describe the clipped model (ASSUMPTIONS A-14.1)"))
    # small-perturbation agreement (no clipping, see above)
    Ji4, Jd4 = _accurate_parts(ctx, xbar)
    te = np.linspace(0.0, LIN_T, 201)
    lin = _linear_dde(Ji4, Jd4, xbar, 0.99 * tm, 0.01, LIN_T, te).y
    linm = _linear_dde(Ji4, Jd4, xbar, 0.99 * tm, -0.01, LIN_T, te).y
    linf = _linear_dde(Ji, Jd, xbar, 0.99 * tm, 0.01, LIN_T, te).y
    res += linear_response_checks(out["nl_0.01"], out["nl_-0.01"], out["nl_0.0"], lin, linm, linf,
                                  xbar)
    return res


def pipeline_checks(ctx, f, sign, t, D, slope_arr) -> list:
    """The pipeline run at f·τm on the candidate's own grid ``t`` (normally the input grid):
    D vs the reference's D of the RK4 solution (:func:`rk4_linear_dde`) on the same grid, with
    the first-order bound of the stated solver tolerances; the trend (falls/grows) by an
    independent rule and the sign of the reported slope. Never raises on any array."""
    t, D = np.asarray(t, float).ravel(), np.asarray(D, float).ravel()
    slope = float(np.asarray(slope_arr, float).ravel()[0])
    g = pipeline_grid(f)
    name = f"pipeline at {f}·τm: "
    ok_t = (t.shape == g.shape and bool(np.all(np.isfinite(t))) and t[0] == 0.0
            and abs(t[-1] - PIPE_T_END) <= 1e-9 * PIPE_T_END and bool(np.all(np.diff(t) > 0)))
    if not ok_t:
        dev_g = float(np.max(np.abs(t - g))) if t.shape == g.shape else math.nan
        return [check_bool(name + "time samples strictly increasing from 0 to 20 s (the input "
                           f"grid pipeline_{f}_t_grid)", False,
                           detail=f"max |t − grid| = {dev_g:.3g} s")]
    tg, X, FR, FL = pipeline_reference(ctx, f)
    return pipeline_band_checks(name, sign, t, D, slope, hermite_at(tg, X, FR, FL, t))  # x̄ = 0


def pipeline_band_checks(name, sign, t, D, slope, dev) -> list:
    """:func:`pipeline_checks` once the reference's deviations ``dev`` (n, len(t)) on the
    candidate's grid ``t`` are known: the candidate's ``D`` within the first-order bound of the
    stated solver tolerances (:func:`d_bound`), its envelope ``slope`` within the band that bound
    allows (:func:`envelope_fit`), and the sign of a determined trend (``sign``: −1 falls, +1
    grows)."""
    D_ref, mean = d_formula(t, dev)
    # the candidate's states are in error by ≤ SAFETY·(AbsTol + RelTol·max|x|) (its solver's
    # stated tolerances, dde23 defaults) and so is each time mean; the reference's own error
    # (RK4, h = τ/32: ≤ 1e−9 of max|x|) is far below
    e = SAFETY * (PIPE_ATOL + PIPE_RTOL * float(np.abs(dev).max()))
    bound = d_bound(dev, mean, e) + 1e-12 * float(np.abs(D_ref).max())
    err = np.abs(D - D_ref) / bound
    ratio = float(np.max(err)) if np.all(np.isfinite(D)) else math.inf
    res = [check(name + "D(t) vs the reference D (RK4 method of steps on the same grid, "
                 "docs/model.md §10 formula), max |ΔD|/bound", ratio, 1.0,
                 "bound = first-order propagation of a state error e = 10·(AbsTol + RelTol·"
                 "max|x|) (the stated tolerances 1e−12, 1e−8; stated safety factor) through D = "
                 "‖dev/|mean|‖: e·sqrt(Σ_i (1/|m_i| + |dev_i|/m_i²)²) per sample; D divides by "
                 "time means as small as min|m_i|, so the bound is wide where D is ill-conditioned",
                 detail=f"min|m_i| = {float(np.min(np.abs(mean))):.2g}, bound/D_ref ≤ "
                        f"{float(np.max(bound / np.maximum(D_ref, 1e-300))):.2g}, e = {e:.2g}")]
    s_ref, s_band, _ = envelope_fit(t, D_ref, bound)
    determined = abs(s_ref) > s_band
    res.append(check(
        name + f"envelope slope of D ({PIPE_WINDOWS} windows, first {PIPE_SKIP} skipped) vs the "
        "reference's, within the band the D bound allows",
        abs(slope - s_ref) if math.isfinite(slope) else math.inf, s_band,
        "first-order propagation of the D bound into the least-squares slope of log D at the "
        "window maxima: Σ_i |(t_i − t̄)/Σ(t − t̄)²|·b_i/D_i",
        detail=f"reference slope {s_ref:.4g} 1/s, candidate {slope:.4g} 1/s; the trend is "
               + (f"determined: D {'falls' if s_ref < 0 else 'grows'}" if determined else
                  "NOT determined at dde23's tolerances (the bound exceeds the slope)")
               + ("; the state norm grows (unstable root) while D, normalised by time means "
                  "of ~1e−9, falls in the accurate solution" if sign > 0 else "")))
    if determined and s_ref * sign > 0:
        res.append(check_bool(name + f"D {'falls' if sign < 0 else 'grows'} (reported slope's "
                              "sign)", bool(math.isfinite(slope) and np.sign(slope) == sign),
                              detail=f"slope {slope:.4g} 1/s"))
    return res


def solver_checks(out, references=None) -> list:
    """16.1's solver checks: the DDE solutions of ``out`` (``unit_x``, ``scalar_x``, ``sys36_x``)
    against the exact method-of-steps solutions, within SAFETY × (AbsTol + RelTol·max|x|) of
    dde23's defaults (max|x| = 1 for the two scalar problems with unit history).
    ``references``: (unit, scalar, 36-state) exact solutions on T_UNIT, T_SCAL, T_36 (default:
    computed; the block-expm one by the exponential's action, ≈ 0.1 s)."""
    if references is None:
        A, B, h = _sys36()
        references = (unit_delay_decay(T_UNIT), scalar_exact("-1/2", "-3/2", "7/10", "1", T_SCAL),
                      linear_exact(A, B, 0.5, T_36, h))
    unit, scalar, X = references
    tol = SAFETY * (1e-6 + 1e-3 * 1.0)
    why = "10 × (AbsTol 1e−6 + RelTol 1e−3 · max|x| = 1): dde23 defaults, stated safety factor"
    return [compare("ẋ = −x(t−1), h = 1 vs piecewise polynomial", out["unit_x"], unit, tol, why),
            compare("ẋ = −x/2 − 3/2·x(t−0.7), h = 1 vs sympy method of steps",
                    out["scalar_x"], scalar, tol, why),
            compare("36-state linear DDE vs block-expm method of steps", out["sys36_x"], X,
                    SAFETY * (1e-6 + 1e-3 * np.abs(X).max()),
                    "10 × (AbsTol + RelTol·max|x|), dde23 defaults")]


def linear_response_checks(nl_p, nl_m, nl_0, lin, linm, linf, xbar) -> list:
    """16.1's small-perturbation checks at 0.99·τm (1 s, no clipping): the nonlinear runs at
    +0.01°, −0.01° and 0° (``nl_p``, ``nl_m``, ``nl_0``, (36, k)) against the linear DDE with the
    accurate central4 (Ji, Jd) from ±0.01° (``lin``, ``linm``) and with the optimiser's forward
    differences from +0.01° (``linf``), all about x̄ (36,): the response x(δ) − x(0) vs the
    linear one (1e−3 relative), its odd part (1e−4) and even part (1e−3), and the
    forward-difference error of the linear prediction (1e−3); reasons in the checks."""
    res = []
    n0 = np.asarray(nl_0, float)
    resp, respm = np.asarray(nl_p, float) - n0, np.asarray(nl_m, float) - n0
    scale = float(np.abs(lin - xbar[:, None]).max())
    drift = float(np.abs(n0 - xbar[:, None]).max())
    res.append(compare("trunk at 0.99·τm, 1 s, 0.01° (no clipping): nonlinear response x(δ) − x(0) vs "
                       "linear DDE with central4 (Ji, Jd)", resp, lin - xbar[:, None],
                       1e-3, "quadratic remainder ≈ δ·|f''|·|x|/|f'| relative with δ = 0.01° = "
                       "1.7e−4 rad and a ratio ≤ 6 (measured ≈ 1.5 from the even part below); "
                       "integration 10·RelTol = 1e−5 and the central4 Jacobian error (step-halving "
                       "difference 5e−3 on entries 1.7e6, 3e−9 relative) are far smaller",
                       rel=True,
                       detail=f"max |x(0) − x̄| of the UNdisturbed nonlinear run = {drift:.3g} "
                              f"rad after 1 s ({drift / scale:.2g} of the response): the equilibrium "
                              f"residual (Newton tol 1e−10 rad/s²) amplified by the near-singular "
                              f"Ji + Jd (eigenvalue −1e−6) — subtracted here"))
    even = 0.5 * (resp + respm)                      # quadratic part (odd terms cancel)
    odd_err = float(np.abs(0.5 * (resp - respm) - (lin - xbar[:, None])).max()) / scale
    res.append(check("trunk at 0.99·τm: odd part ½(x(+δ) − x(−δ)) of the nonlinear response vs the "
                     "linear DDE (quadratic remainder removed)", odd_err, 1e-4,
                     "cubic remainder ~δ² = 3e−8, integration 10·RelTol 1e−6 = 1e−5 for each of "
                     "three runs, central4 Jacobian 3e−9: 1e−4 covers 3·1e−5 with margin"))
    res.append(check("trunk at 0.99·τm: nonlinear response is odd in δ to O(δ²) (±0.01°)",
                     float(np.abs(even).max()) / scale, 1e-3,
                     "even part = quadratic remainder ≈ |f''|/|f'|·δ relative; δ = 1.7e−4 rad and "
                     "an O(1) ratio give ~2e−4, ×5 safety",
                     detail=f"linear −δ run symmetric to {float(np.abs((lin - xbar[:, None]) + (linm - xbar[:, None])).max()) / scale:.2g}"))
    res.append(check("trunk at 0.99·τm: forward-difference (Ji, Jd) of the optimiser vs central4 — "
                     "size of the FD error in the linear prediction",
                     float(np.abs(linf - lin).max()) / scale, 1e-3,
                     "forward FD error of Ji ≈ 0.19 absolute (h·|f''|/2 on entries ~1.7e6), "
                     "1e−7 relative, amplified along the near-singular direction; 1e−3 stated bound"))
    return res


def growth_check(g0: float, root: float, gl: float, pin: dict):
    """16.1's growth check at 1.25·τm: the nonlinear run's late growth rate ``g0`` of ‖x − x̄‖
    (30 s, no clipping, fitted on [25, 30] s) against the real part ``root`` of the
    pseudospectral rightmost root, 3 % relative (reason in the check); ``gl``: the linear DDE's
    rate by the same fit, ``pin``: pinned_16_1's record (detail)."""
    return compare("trunk at 1.25·τm, 30 s without clipping: growth rate of ‖x − x̄‖ on [25, 30] s "
                   "vs pseudospectral rightmost root — relies on the left/right asymmetry of "
                   "the pinned α* (the growing mode is lateral, the disturbance sagittal)",
                   np.array([g0]), np.array([root]), 0.03, "contamination by the non-growing modes at t = 25 s ≲ 4 % of the "
                   "amplitude (‖x‖ floor 1.6e−5 vs 4.6e−4), decaying as e^(−s t): mean slope "
                   "error ≲ s·1.3 % ≈ 0.006 1/s, ×2 safety → 3 % relative", rel=True,
                   detail=f"nonlinear {g0:.5g} 1/s, root {root:.5g} 1/s; the linear DDE from the "
                          f"disturbance alone, same fit: {gl:.4g} 1/s (its unstable mode has "
                          f"not yet taken over at 30 s; presumably the nonlinear run's is also "
                          f"fed by the undisturbed drift below — not investigated further); the "
                          f"mode is excited through the asymmetry max|α_R − α_L| = "
                          f"{pin['asymmetry']:.3g} of the pinned α* ({pin['n_pairs']} pairs): "
                          f"a symmetric optimum gives a negative rate (issue 25)")


@task("16.1", kind="closed form",
      reference="exact method-of-steps solutions of linear DDEs (piecewise polynomial, sympy "
                "exact rational, block-expm for 36 states); D(t) formula written out; D trend of a "
                "linear 36-state system below/above its delay margin; on the trunk: D(t) at "
                "0.5–1.25·τm, late growth vs the pseudospectral rightmost root, and the nonlinear "
                "response vs the linear delay system from the same disturbance")
def outputs_16_1(ctx) -> dict[str, np.ndarray]:
    out = {}
    r = solve_dde(lambda t, x, xd: -xd, (0.0, 10.0), [1.0], 1.0)
    out["unit_x"] = r.sol(T_UNIT)[0]
    r = solve_dde(lambda t, x, xd: -0.5 * x - 1.5 * xd, (0.0, 6.0), [1.0], 0.7)
    out["scalar_x"] = r.sol(T_SCAL)[0]
    A, B, h = _sys36()
    r = solve_dde(lambda t, x, xd: A @ x + B @ xd, (0.0, 4.0), h, 0.5)
    out["sys36_x"] = r.sol(T_36)
    for f in (0.5, 1.25):
        r = _pipeline(ctx, f)
        t = pipeline_grid(f)                             # the input grid, not the solver's steps
        D = distance_from_equilibrium(t, r.sol(t), np.zeros(36))
        out[f"pipeline_{f}_t"] = t
        out[f"pipeline_{f}_D"] = D
        out[f"pipeline_{f}_slope"] = np.array([stability_trend(t, D, n_windows=PIPE_WINDOWS,
                                                               skip_first=PIPE_SKIP).slope])
    out.update({"model_" + k: v for k, v in model_outputs_16_1(ctx).items()})
    return out


@outputs_16_1.checks
def checks_16_1(ctx, out) -> list:
    res = solver_checks(out)
    for f, sign in ((0.5, -1), (1.25, +1)):
        res += pipeline_checks(ctx, f, sign, out[f"pipeline_{f}_t"], out[f"pipeline_{f}_D"],
                               out[f"pipeline_{f}_slope"])
    res.extend(model_checks_16_1(ctx, {k[6:]: v for k, v in out.items() if k.startswith("model_")}))
    return res
