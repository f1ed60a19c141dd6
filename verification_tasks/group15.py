"""Group 15 — time-delay analysis (task 15.1; tdinvest.m, tdfind.m, tdfmax.m — docs/model.md §9).

Generic, model-independent part (this file, done):
  * closed-form delay margins — scalar ẋ = a x + b x(t − τ): ω = √(b² − a²), τm = arccos(−a/b)/ω;
    second order ẍ + cẋ + kx = −g x(t − τ): ω² from (k − ω²)² + c²ω² = g²,
    τ = (π − atan2(cω, k − ω²))/ω; a block-diagonal system (margin = min of the blocks);
    derivations in docs/delay_analysis.md;
  * an independent implementation — the spectral abscissa of the seeded rank-deficient 36×36
    trunk-like system by Chebyshev pseudospectral discretisation of the DDE's infinitesimal
    generator (Breda–Maset–Vermiglio), which must be < 0 at 0.99·τm and > 0 at 1.01·τm.
    Since issue 10 the eigenvalues come from the reduced generator (history of Jd's nonzero
    rows only: 468 instead of 900 states at N = 24, 252 instead of 468 for the trunk at N = 12);
    its spectrum is the full generator's minus eigenvalues of the collocated d/dθ far in the
    left half-plane (proof in references/pseudospectral.py), ``rightmost_roots`` falls back to
    the full matrix when a returned root is not clear of them, and tests/test_delay_margin.py
    checks reduced against full. Same roots, ≈ 1/6 of the cost: the reference is unchanged.

Model part (``model_outputs_15_1`` / ``model_checks_15_1``): for normal (58.1°), hypo (32.1°) and
hyper (84.1°) lordosis at 200 N, the optimum's stability margin, the delay margin τm from Chen's
sweep, checked against the pseudospectral rightmost root (sign at 0.99/1.01·τm, root on the axis
at τm), and the nonlinear simulation at 0.99·τm approaching equilibrium. The other delay factors
are task 16.1. Shared work (optimum, margin, simulations) is memoised in ``ctx``.
"""
from __future__ import annotations

import math

import numpy as np

from spine_ref.analysis.optimize import evaluate_point
from spine_ref.pipeline.spine_main import Scenario
from spine_ref.pipeline.spinedyn import spinedyn
from spine_ref.analysis.tdinvest import tdinvest
from verification_tasks.references.closed_form_delay import (BLOCKS, block_diagonal, scalar_margin,
                                                         second_order, second_order_crossings)
from verification_tasks.references.linear_dde_exact import trunk_like_delay_system
from verification_tasks.references.pseudospectral import rightmost_roots, spectral_abscissa

from .group03 import HAND_ROW
from .group12 import critical_eig_spread, fd_roundoff_rows, thesis_optimum as _g12, twin_parts
from .references.trunk_rhs import resting_acceleration
from .registry import check, check_bool, compare, task

SCALAR = [(-1.0, -2.0), (0.0, -1.0), (0.5, -1.0), (-3.0, -3.5), (2.0, -10.0)]
SECOND = [(0.5, 1.0, 2.0), (1.0, 4.0, 10.0), (0.2, 1.0, 0.5)]
# brentq-refined crossings: ≈ 1e2·eps relative in ω for these O(1) cases, ×50 for θ and τ = θ/ω
REL_TOL = 1e-12
REL_TOL_REASON = ("crossing refined by brentq to 4·eps in ω; |μ|−1 round-off of a few eps "
                  "amplified ≤ 1e2 by 1/(ω·d|μ|/dω) for these O(1) cases, ×50 for θ, τ = θ/ω")


# ---- the trunk model (shared with group16 through ctx.memo) -----------------------------------
THESIS_CASE, THESIS_LOAD = "normal_58.1", 200.0
CASES_15 = ("normal_58.1", "hypolordosis_32.1", "hyperlordosis_84.1")   # all at 200 N
PS_N = 12   # pseudospectral degree: rightmost roots of the trunk at N = 12 and N = 24 agree to
            # ≤ 1e-8 1/s after Newton polishing (measured, docs/delay_analysis.md); N = 12 is 8× cheaper


def thesis_problem(ctx, case=THESIS_CASE, load_N=THESIS_LOAD):
    """(problem, pieces) of the docs/model.md §11 scenario, from the shared optimum record."""
    d = _shared_optimum(ctx, case, load_N)
    return d["problem"], d["pieces"]


def _shared_optimum(ctx, case, load_N) -> dict:
    # one record for all tasks: group12.thesis_optimum memoises ("thesis_optimum", case, load_N)
    # as a dict {model, scenario, problem, pieces, result}

    return _g12(ctx, case, load_N)


def thesis_optimum(ctx, case=THESIS_CASE, load_N=THESIS_LOAD):
    """The OptimizationResult of optimize(problem, n_starts=5, seed=0) (shared record)."""
    return _shared_optimum(ctx, case, load_N)["result"]


def thesis_delay(ctx, case=THESIS_CASE, load_N=THESIS_LOAD):
    """(Ji, Jd, DelayMarginResult) at the optimum (memoised)."""
    def run():
        problem = thesis_problem(ctx, case, load_N)[0]
        Ji, Jd = problem.jacobian_parts(thesis_optimum(ctx, case, load_N).alpha)
        return Ji, Jd, tdinvest(Ji, Jd)
    return ctx.memo(("thesis_delay_margin", case, load_N), run)


#: Bounds a delay margin must meet before any simulation is run on it (docs/model.md §9; derived):
#: τm ≥ 10 ms — a sixth of docs/model.md §9's 60 ms reflex floor (the hyperlordotic case legitimately has
#: 54.5 ms), and the bound on the simulation's cost: the method of steps takes ≥ t_end/τ steps
#: (5 s at 1e−5 s would be ≥ 5e5 Radau steps, a hang); τm·ω_c ≤ 2π (the phase θ = ω_c·τm of
#: the first crossing lies in (0, 2π]), and (τm, ω_c) a root of the characteristic matrix:
#: σmin/σmax of Δ(jω_c) = jω_cI − Ji − Jd·e^(−jω_c·τm) ≤ 1e−8 (1e4 × the 1e−12 of the full check:
#: a gate, not the measurement; a wrong phase sign gives e^(+jθ), σmin/σmax ~ 1e−3…1).
SANE_MIN_TAU_S = 0.01
SANE_SINGULAR = 1e-8


def singular_ratio(Ji, Jd, tau, omega) -> float:
    """σmin/σmax of the characteristic matrix Δ(jω) = jωI − Ji − Jd·e^(−jωτ) (0 for a root)."""
    D = 1j * omega * np.eye(Ji.shape[0]) - Ji - Jd * np.exp(-1j * omega * tau)
    sv = np.linalg.svd(D, compute_uv=False)
    return float(sv[-1] / sv[0])


def delay_inputs_sanity(Ji, Jd, tau_m, omega_c) -> tuple[bool, str]:
    """(ok, reason): the delay-margin inputs of a simulation checked on the reference side before
    any long run (issue 13): finite, ≥ 10 ms, phase ≤ 2π, a root of Δ(jω)."""
    tm, wc = float(tau_m), float(omega_c)
    if not (math.isfinite(tm) and math.isfinite(wc)):
        return False, f"τm = {tm!r}, ω_c = {wc!r} not finite"
    if tm < SANE_MIN_TAU_S:
        return False, (f"τm = {tm:.4g} s below {SANE_MIN_TAU_S:g} s (a sixth of docs/model.md §9's 60 ms "
                       f"floor; the 5 s simulation would need ≥ {5.0 / max(tm, 1e-300):.3g} steps)")
    if not (0.0 <= wc * tm <= 2 * math.pi * (1 + 1e-12)):
        return False, f"phase ω_c·τm = {wc * tm:.4g} rad outside [0, 2π]"
    ratio = singular_ratio(Ji, Jd, tm, wc)
    if not ratio <= SANE_SINGULAR:
        return False, (f"(τm, ω_c) = ({tm:.4g} s, {wc:.4g} rad/s) is not a root of the "
                       f"characteristic matrix: σmin/σmax = {ratio:.3g} > {SANE_SINGULAR:g}")
    return True, f"τm = {tm:.4g} s, ω_c = {wc:.4g} rad/s, σmin/σmax(Δ) = {ratio:.2g}"


def thesis_delay_sanity(ctx, case=THESIS_CASE, load_N=THESIS_LOAD) -> tuple[bool, str]:
    """:func:`delay_inputs_sanity` of the case's (Ji, Jd, τm, ω_c) (memoised)."""
    def run():
        Ji, Jd, dm = thesis_delay(ctx, case, load_N)
        return delay_inputs_sanity(Ji, Jd, dm.tau_m, dm.omega_c)
    return ctx.memo(("thesis_delay_sanity", case, load_N), run)


class DelayInputsRejected(Exception):
    """The delay margin failed :func:`delay_inputs_sanity`: no simulation is run on it."""


def thesis_sim(ctx, factor, case=THESIS_CASE, load_N=THESIS_LOAD, **scenario):
    """spinedyn at factor·τm (Scenario defaults: 5 s, dde23 tolerances, no clipping) (memoised).
    Raises :class:`DelayInputsRejected` when τm fails the sanity check (never a long run on a
    wrong τm)."""
    ok, why = thesis_delay_sanity(ctx, case, load_N)
    if not ok:
        raise DelayInputsRejected(f"{case}: delay-margin inputs rejected before simulating: {why}")

    def run():
        Ji, _, dm = thesis_delay(ctx, case, load_N)
        sc = Scenario(case=case, load_N=load_N, **scenario)
        return spinedyn(ctx.thesis_model(case, load_N), thesis_optimum(ctx, case, load_N).alpha,
                        sc, factor * dm.tau_m, Ji=Ji)
    return ctx.memo(("thesis_sim", case, load_N, float(factor), tuple(sorted(scenario.items()))),
                    run)


#: Allowed |θ̈| at the delayed equilibrium, rad/s²: a residual r makes the undisturbed state
#: drift by ≲ r·t²/2 = 1.3e−8 rad over the 5 s run at 1e−9 — below 1e−4 of the 0.01°
#: (1.7e−4 rad) disturbance; plus the reference's own round-off (trunk_rhs scale, ≈ 3e−9).
XBAR_ACC_TOL = 1e-9


def xbar_check(ctx, case, load_N, xbar, alpha=None):
    """The simulation's delayed equilibrium x̄ (36,) against the FULL nonlinear delay model
    evaluated on the reference side (references.trunk_rhs: Pinocchio, legacy chain, docs/model.md §7
    formulas typed, swing–twist discs, hand-typed load) with x(t − τ) = x̄: θ̇̄ = 0 and θ̈ = 0, at
    the activations ``alpha`` (default: the port's optimum of the case)."""
    name = (f"{case}: delayed equilibrium x̄ of the simulation: |θ̈(x̄, x(t−τ) = x̄)| of the full "
            f"nonlinear model, evaluated independently (Pinocchio, legacy chain, docs/model.md §7)")
    xbar = np.asarray(xbar, float)
    if xbar.shape != (36,) or not np.all(np.isfinite(xbar)):
        return check_bool(name, False, detail=f"no finite x̄ (shape {xbar.shape})")
    sc = Scenario(case=case, load_N=load_N)
    m = ctx.thesis_model(case, load_N)
    a = thesis_optimum(ctx, case, load_N).alpha if alpha is None else np.asarray(alpha, float)
    qdd, scale, d = resting_acceleration(
        m.params, m.names, xbar[:18], a, q=sc.q, Gp=sc.Gp, scaling=sc.reflex_scaling,
        load_rows=[HAND_ROW], load_magnitudes_N=[load_N], load_kinds=["dead"])
    err = max(float(np.max(np.abs(qdd))), 1e3 * float(np.max(np.abs(xbar[18:]))))
    return check(name, err, XBAR_ACC_TOL + scale,
                 "1e−9 rad/s² (drift ≤ r·t²/2 = 1.3e−8 rad in 5 s, < 1e−4 of the disturbance) "
                 "plus the reference's round-off 64·eps·‖Mm⁻¹‖∞·max Σ|terms|; θ̇̄ must be 0 "
                 "(weighted 1e3 1/s)",
                 detail=f"max|θ̈| = {float(np.max(np.abs(qdd))):.3g} rad/s², round-off "
                        f"{scale:.2g}; max|θ̄| = {float(np.max(np.abs(xbar[:18]))):.3g} rad, "
                        f"Σ T = {d['sum_T_N']:.6g} N")


def model_outputs_15_1(ctx) -> dict[str, np.ndarray]:
    """Candidate side: τm, ω_c (tdinvest at the optimum), the optimum's max Re eig, the D(t)
    verdict at 0.99·τm (1 = "approaching equilibrium") for each case of CASES_15 (200 N). The
    simulation is run only on a τm that passed :func:`delay_inputs_sanity`."""
    tau, om, mre, verdict, slope = [], [], [], [], []
    for case in CASES_15:
        ctx.progress(f"15.1: {case}: optimum, delay margin, simulation at 0.99·τm")
        opt = thesis_optimum(ctx, case)
        _, _, dm = thesis_delay(ctx, case)
        tau.append(dm.tau_m)
        om.append(dm.omega_c)
        mre.append(opt.max_real_eigenvalue)
        try:
            r = thesis_sim(ctx, 0.99, case)
        except DelayInputsRejected:
            r = None                     # the reference side reports why (model_checks_15_1)
        verdict.append(float(r is not None and r.trend is not None
                             and r.trend.verdict == "approaching equilibrium"))
        slope.append(r.trend.slope if r is not None and r.trend is not None else math.nan)
    return {"tau_m": np.array(tau), "omega_c": np.array(om), "max_re_eig": np.array(mre),
            "approaching_099": np.array(verdict), "slope_099": np.array(slope)}


def singular_band(Ji, Jd, tau, omega) -> float:
    """Relative half-width f of the band ω·(1 ± f) around ω in which Δ(jω') = jω'I − Ji −
    Jd·e^(−jω'τ) stays singular to round-off, σmin/σmax ≤ n·eps (the floor of an exactly singular
    matrix evaluated in floating point). No double-precision method can place the crossing
    frequency better than this band; at the trunk's quasi-static crossings (ω_c ~ 1e−6…1e−3
    rad/s) it is percent-wide. Geometric search from 1e−6, then 30 bisection steps (f to ~1e−9
    of itself); 1.0 if the band reaches 0 or 2ω on both sides."""
    n = Ji.shape[0]
    floor = n * np.finfo(float).eps

    def singular(w):
        return singular_ratio(Ji, Jd, tau, w) <= floor

    def side(sign):
        lo, hi = 0.0, 1e-6
        while hi < 1.0 and singular(omega * (1 + sign * hi)):
            lo, hi = hi, 2 * hi
        if hi >= 1.0:
            return 1.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if singular(omega * (1 + sign * mid)) else (lo, mid)
        return lo
    return float(max(side(+1), side(-1)))


#: where oracle.compare leaves the candidate's 12.2 arrays for 15.1 (ctx.memo key): 15.1's trunk
#: numbers are recomputed from the candidate's OWN optima, read from its task_12_2 file
CANDIDATE_12_2 = ("candidate_arrays", "12.2")


def candidate_alpha(ctx, case, load_N=THESIS_LOAD):
    """(α, where): the α that 15.1's trunk numbers are recomputed at — the candidate's own
    optimum of the case from its 12.2 file when oracle.compare runs (``CANDIDATE_12_2``), else the
    port's optimum; (None, reason) when the candidate gave no usable 12.2 file."""
    cand = ctx.memo(CANDIDATE_12_2, lambda: None)
    if cand is None:
        return np.asarray(thesis_optimum(ctx, case, load_N).alpha, float), "spine_ref's optimum"
    if isinstance(cand, str):
        return None, cand
    key = f"alpha_{case}_{load_N:g}N"
    if key not in cand:
        return None, f"the candidate's task_12_2 has no array for {key}"
    return np.asarray(cand[key], float).ravel(), "the candidate's task_12_2 file"
def crossing_sensitivity(Ji, Jd, tau, omega, Ei, Ed) -> dict:
    """First-order bands of the crossing (τm, ω_c) when Ji, Jd carry row-wise errors Ei, Ed.
    The root s = jω of Δ(s) = sI − Ji − Jd·e^(−sτ) with left/right null vectors w, v (singular
    vectors of σmin): ds = wᴴ(δJi + δJd·e^(−sτ))v / c and ∂s/∂τ = −s·wᴴJd·e^(−sτ)v / c,
    c = wᴴ(I + τJd·e^(−sτ))v (implicit function theorem on det Δ). The crossing moves by
    δτ = −Re ds / Re ∂s/∂τ, |δτ| ≤ (Σ_k|w_k|(Ei_k + Ed_k))(Σ_j|v_j|)/|c| / |Re ∂s/∂τ|, and
    |δω| ≤ |ds| + |∂s/∂τ|·|δτ|."""
    n = Ji.shape[0]
    e = np.exp(-1j * omega * tau)
    D = 1j * omega * np.eye(n) - Ji - Jd * e
    U, sv, Vh = np.linalg.svd(D)
    w, v = U[:, -1], Vh[-1].conj()
    c = complex(w.conj() @ (v + tau * e * (Jd @ v)))
    ds_tau = complex(-1j * omega * e * (w.conj() @ (Jd @ v)) / c) if abs(c) > 0 else complex(math.nan)
    dsJ = float(np.abs(w) @ (Ei + Ed)) * float(np.abs(v).sum()) / max(abs(c), 1e-300)
    dre = abs(ds_tau.real)
    band_tau = dsJ / dre if dre > 0 else math.inf
    band_omega = dsJ + abs(ds_tau) * band_tau
    return {"band_tau": band_tau, "band_omega": band_omega, "dre_dtau": ds_tau.real,
            "ds_tau": ds_tau,
            "ds_J": dsJ, "sigma_max": float(sv[0])}


def stability_margin_check(case, mre):
    """15.1's premise on the candidate's max Re λ ``mre`` of its optimum: the optimiser's
    eigenvalue constraint Re λ ≤ −margin (1e−6 1/s) met within fmincon's default
    ConstraintTolerance 1e−6, as max(mre + 1e−6, 0) ≤ 1e−6."""
    return check(f"{case}: optimum meets the stability margin (max Re eig ≤ −1e−6 1/s)",
                 max(mre + 1e-6, 0.0), 1e-6,
                 "optimiser's eigenvalue constraint Re λ ≤ −margin (1e−6 1/s) within its "
                 "constraint tolerance, fmincon's default ConstraintTolerance 1e−6",
                 detail=f"max Re eig {mre:.6g} 1/s")


def max_re_check(case, where, mre, mre_ref, band_mre, first_mre):
    """15.1's candidate max Re eig ``mre`` vs the reference's ``mre_ref`` at the candidate's α,
    within ``band_mre`` (group12.critical_eig_spread: 4 × the twins' spread + LAPACK's term;
    ``first_mre``, its first-order bound, for the detail)."""
    return check(f"{case}: max Re eig vs max Re λ of the reference's J(α) at the "
                 f"candidate's α ({where})", abs(mre - mre_ref), band_mre,
                 "4 × the spread of max Re λ over three twin Jacobians of step δ·(1 ± "
                 "2⁻¹⁰), δ·(1 + 2⁻⁹) at the same α (the forward-difference round-off another "
                 "implementation's own Jacobian legitimately has) + κ·64·eps·‖J‖₂ (LAPACK)",
                 detail=f"reference {mre_ref:.6g} 1/s, band {band_mre:.2g} (first-order "
                        f"worst case {first_mre:.2g}) 1/s")


def trunk_margin_checks(ctx, case, tm, wc, mre, a, where) -> tuple[list, bool]:
    """The delay-margin checks of one case at the α the candidate's numbers belong to (its 12.2
    optimum): τm, ω_c, max Re λ against the reference's recomputation at α with the bands of a
    candidate's legitimate Jacobian round-off; the pseudospectral roots of J(α). Returns (checks,
    sane): ``sane`` = a simulation may be run on (τm, ω_c)."""
    problem = thesis_problem(ctx, case)[0]
    res = []
    if a is None or a.shape != (90,) or not np.all(np.isfinite(a)) or a.min() < -1e-6 \
            or a.max() > 1 + 1e-6:
        why = where if a is None else (f"α from {where}: shape {a.shape}, not 90 finite "
                                       "activations in [0, 1] (to 1e−6)")
        res.append(check_bool(f"{case}: the optimum the delay margin belongs to (the "
                              "candidate's 12.2 α) is usable", False, detail=why))
        return res, False
    Ji, Jd = problem.jacobian_parts(a)
    pt = evaluate_point(problem, a, 1e-6)
    mre_ref = float(pt["max_real_eigenvalue"])
    if not mre_ref < 0:
        res.append(check_bool(f"{case}: the candidate's optimum α ({where}) is stable at zero "
                              "delay (max Re λ(J(α)) < 0, recomputed)", False,
                              detail=f"max Re λ = {mre_ref:.4g} 1/s: no delay margin to check"))
        return res, False
    Ei, Ed = fd_roundoff_rows(ctx, case, THESIS_LOAD, a)
    _, band_mre, first_mre = critical_eig_spread(ctx, case, THESIS_LOAD, a)
    res.append(stability_margin_check(case, mre))
    res.append(max_re_check(case, where, mre, mre_ref, band_mre, first_mre))
    dm = ctx.memo(("15.1", "tdinvest_at", case, a.tobytes()), lambda: tdinvest(Ji, Jd))
    tr, wr = float(dm.tau_m), float(dm.omega_c)
    if not (math.isfinite(tr) and tr > 0 and math.isfinite(wr)):
        ok = (tm == tr) if not math.isnan(tr) else math.isnan(tm)
        res.append(check_bool(f"{case}: τm recomputed at the candidate's α is {tr!r} "
                              "(delay-independent or unstable at 0): the candidate says the "
                              "same", bool(ok), detail=f"candidate τm = {tm!r}, {dm.message}"))
        return res, False
    tw = ctx.memo(("15.1", "twin_tdinvest", case, a.tobytes()),
                  lambda: [tdinvest(ti, td) for ti, td in twin_parts(ctx, case, THESIS_LOAD, a)])
    spread_t = max(abs(float(d.tau_m) - tr) for d in tw)
    spread_w = max(abs(float(d.omega_c) - wr) for d in tw)
    checks, sane = crossing_checks(case, where, Ji, Jd, Ei, Ed, tm, wc, tr, wr, spread_t,
                                   spread_w)
    return res + checks, sane


def tau_band(spread_t: float, tr: float) -> float:
    """15.1's τm band: 4 × the twins' spread of τm ``spread_t`` + brentq's 1e−9 relative of the
    reference's τm ``tr`` (∞ when not finite). 4×: three twins sample the round-off pattern; a
    candidate's is another draw of the same size (the first-order bound of crossing_sensitivity
    is in the detail: at the quasi-static crossings, a near-double root, it overestimates by
    orders of magnitude)."""
    band_t = 4 * spread_t + 1e-9 * tr
    return band_t if math.isfinite(band_t) else math.inf


def bracket_factor(band_t: float, tr: float) -> float:
    """f of the pseudospectral bracket (1 ∓ f)·τm: 2 × the relative τm band, at least 1 %
    (the root must move off the axis by more than Newton's floor), at most 50 %."""
    return min(0.5, max(0.01, 2 * band_t / tr))


def crossing_checks(case, where, Ji, Jd, Ei, Ed, tm, wc, tr, wr, spread_t, spread_w):
    """The checks of :func:`trunk_margin_checks` on a candidate's (τm, ω_c) once the reference's
    crossing (tr, wr) of (Ji, Jd) is known, with row-wise round-off (Ei, Ed) and the twins'
    spreads of τm and ω_c (``spread_t``, ``spread_w``): τm within :func:`tau_band`, the sanity
    gate, the pseudospectral bracket and root, ω_c within the singular band plus the twins',
    Δ(jω_c) singular. Returns (checks, sane)."""
    res = []
    sens = crossing_sensitivity(Ji, Jd, tr, wr, Ei, Ed)
    band_t = tau_band(spread_t, tr)
    res.append(check(f"{case}: τm vs the reference's τm of J(α) at the candidate's α "
                     f"({where})", abs(tm - tr), band_t,
                     "4 × the spread of τm over three twin Jacobians of step δ·(1 ± 2⁻¹⁰, "
                     "1 + 2⁻⁹) at the same α — the forward-difference round-off another "
                     "implementation's own Jacobian legitimately has (as 12.5's twin) — plus "
                     "brentq's 1e−9 relative",
                     detail=f"reference τm = {tr:.9g} s, ω_c = {wr:.4g} rad/s; twins' τm spread "
                            f"{spread_t:.3g} s, ω_c spread {spread_w:.3g} rad/s; band "
                            f"{band_t:.3g} s ({band_t / tr:.2g} relative); first-order bound "
                            f"{sens['band_tau']:.3g} s; Re ∂s/∂τ = {sens['dre_dtau']:.3g} 1/s²"))
    sane, why = delay_inputs_sanity(Ji, Jd, tm, wc)
    res.append(check_bool(f"{case}: delay-margin inputs sane before simulating (τm finite, "
                          f"≥ 10 ms, ω_c·τm ≤ 2π, Δ(jω_c) singular to 1e−8)", sane, detail=why))
    if not sane:
        return res, False
    f = bracket_factor(band_t, tr)
    a_lo = rightmost_roots(Ji, Jd, (1 - f) * tm, N=PS_N, k=3, refine=True)[0].real
    a_hi = rightmost_roots(Ji, Jd, (1 + f) * tm, N=PS_N, k=3, refine=True)[0].real
    res.append(check_bool(
        f"{case}: pseudospectral rightmost root of J(α) < 0 at (1 − f)·τm and > 0 at "
        f"(1 + f)·τm, f = max(1 %, 2·band/τm)",
        bool(a_lo < 0 < a_hi),
        detail=f"f = {f:.3g}; τm = {tm:.6g} s, ω_c = {wc:.4g} rad/s; α(lo) = {a_lo:.3e}, "
               f"α(hi) = {a_hi:.3e} 1/s (N = {PS_N}, Newton-polished)"))
    s = rightmost_roots(Ji, Jd, tm, N=PS_N, k=4, refine=True)
    top = s[np.argmin(np.abs(s - 1j * wc))]
    tol_re = abs(sens["dre_dtau"]) * band_t + 1e-9
    res.append(check(f"{case}: |Re s| of the pseudospectral root nearest jω_c at τm",
                     abs(top.real), tol_re,
                     "|Re ∂s/∂τ|·(τm band) + 1e−9: the root crosses the axis at the reference's "
                     "τm, the candidate's τm may lie anywhere in its band; 1e−9: Newton's "
                     "eps·‖Ji‖/|Δ′| floor",
                     detail=f"s = {top.real:.3e} + {top.imag:.6g}j"))
    band = singular_band(Ji, Jd, tm, wc)
    band_w = 4 * spread_w + abs(complex(sens["ds_tau"])) * band_t
    tol_w = max(1e-3, band) + band_w / max(abs(top.imag), 1e-300)
    res.append(compare(f"{case}: ω_c vs Im s of the pseudospectral root at τm",
                       np.array([wc]), np.array([abs(top.imag)]), tol_w,
                       "the band around ω_c where Δ(jω) stays singular to round-off "
                       f"(σmin/σmax ≤ n·eps, here ±{band:.2g} relative; floor 1e−3) plus the "
                       "4 × the twins' spread of ω_c plus |∂s/∂τ|·(τm band), relative",
                       rel=True))
    ratio = singular_ratio(Ji, Jd, tm, wc)
    dJ = math.sqrt(Ji.shape[0]) * float(np.linalg.norm(Ei + Ed))
    tol_s = 1e-12 + (dJ + (1 + tm * float(np.linalg.norm(Jd, 2))) * band_w
                     + wc * float(np.linalg.norm(Jd, 2)) * band_t) / sens["sigma_max"]
    res.append(check(f"{case}: Δ(jω_c) = jω_cI − Ji − Jd·e^(−jω_c τm) is singular",
                     ratio, tol_s,
                     "1e−12 (n·eps plus brentq) + (‖δJ‖₂ + ‖∂Δ/∂ω‖·δω + ‖∂Δ/∂τ‖·δτ)/σmax "
                     "(Weyl): the candidate's Jacobian round-off (‖δJ‖₂ ≤ √n‖E‖₂) and its "
                     "(τm, ω_c) bands (δω = 4·twin spread + |∂s/∂τ|·δτ)"))
    return res, True


def model_checks_15_1(ctx, out: dict) -> list:
    """Reference side, per case: the candidate's τm, ω_c, max Re λ against the reference's
    recomputation FROM THE CANDIDATE'S OWN α (its 12.2 file; the optimum is not unique and τm is a
    property of the point), with bands from the forward-difference round-off a candidate's own
    Jacobian legitimately has (:func:`crossing_sensitivity`); the Chebyshev pseudospectral
    rightmost root of J(α) (no Chen sweep involved) at (1 ∓ f)·τm and at τm; the simulation
    verdict at 0.99·τm. Never raises on any array of the declared shapes."""
    res = []
    for i, case in enumerate(CASES_15):
        tm, wc = float(out["tau_m"][i]), float(out["omega_c"][i])
        mre = float(out["max_re_eig"][i])
        a, where = candidate_alpha(ctx, case)
        checks, sane = trunk_margin_checks(ctx, case, tm, wc, mre, a, where)
        res += checks
        if not sane:
            continue
        sim = thesis_sim(ctx, 0.99, case)
        # x̄ of the simulation behind the verdict (spine_ref's; a candidate's x̄ is checked in 16.1
        # from its undisturbed run)
        res.append(xbar_check(ctx, case, THESIS_LOAD, sim.x_bar))
        ok = bool(out["approaching_099"][i] == 1.0)
        below = tm < 0.06
        if case == THESIS_CASE:
            name = (f"{case}: nonlinear simulation at 0.99·τm (5 s, 0.01° of body 0): D(t) "
                    f"approaching equilibrium (thesis: stable)")
        else:
            ok = ok or (sim.trend is not None and sim.trend.verdict == "inconclusive"
                        and float(out["slope_099"][i]) < 0)
            name = (f"{case}: nonlinear simulation at 0.99·τm: D(t) approaching equilibrium, or "
                    f"'inconclusive' with a falling envelope (verdict: "
                    f"{sim.trend.verdict if sim.trend else sim.status})")
        res.append(check_bool(name, ok, detail=f"status {sim.status}; "
                              f"{sim.trend.message if sim.trend else sim.message}"
                              + ("; τm < 0.06 s: the posture counts as unstable (docs/model.md §9)"
                                 if below else "")))
    return res


def closed_form_checks(out) -> list:
    """15.1's closed-form checks: the scalar margins (τm, ω), delay independence, the
    second-order and block-diagonal τm of ``out`` against the closed forms, relative to REL_TOL
    (reason REL_TOL_REASON)."""
    res = []
    # scalar closed form
    ref_t, ref_w = (np.array(v) for v in zip(*(scalar_margin(a, b) for a, b in SCALAR)))
    res.append(compare("scalar τm vs arccos(−a/b)/√(b²−a²)", out["scalar_tau_m"], ref_t,
                       REL_TOL, REL_TOL_REASON, rel=True))
    res.append(compare("scalar ω vs √(b²−a²)", out["scalar_omega_c"], ref_w, REL_TOL,
                       REL_TOL_REASON, rel=True))
    res.append(check_bool("scalar |b| ≤ −a is delay-independent (τm = ∞)",
                          bool(np.all(out["scalar_delay_independent"] == 1.0))))
    # second-order closed form
    ref2 = [min(t for _, t in second_order_crossings(*p)) for p in SECOND]
    res.append(compare("second-order τm vs quartic modulus + phase", out["second_tau_m"],
                       np.array(ref2), REL_TOL, REL_TOL_REASON, rel=True))
    # block diagonal: min of the blocks' closed forms (scalar 1.2092 s, second order 0.2580 s)
    ref_block = min(scalar_margin(-1.0, -2.0)[0], ref2[0])
    res.append(compare("block-diagonal τm = min of blocks", out["block_tau_m"],
                       np.array([ref_block]), REL_TOL, REL_TOL_REASON, rel=True))
    return res


#: the 36×36 system's τm must lie in [1 ms, 10 s] before the pseudospectral checks run on it: a
#: gate, not a measurement — about two decades either side of the system's τm = 0.0793 s, so that
#: garbage (0, ∞, a sign slip's huge value) is refused before three N = 24 discretisations (≈ 3 s)
SYS36_TAU_RANGE_S = (1e-3, 10.0)


def sys36_usable(tm: float) -> bool:
    """The 36×36 system's τm usable for the pseudospectral checks: finite, in SYS36_TAU_RANGE_S."""
    lo, hi = SYS36_TAU_RANGE_S
    return bool(math.isfinite(tm) and lo <= tm <= hi)


def sys36_root_checks(roots, omega_c) -> list:
    """The 36×36 system's checks at τm on the Newton-polished pseudospectral ``roots``: the root
    nearest jω_c lies on the imaginary axis (|Re s| ≤ 1e−9: Re s ≈ (dRe s/dτ ≈ 5 1/s²)·δτ with
    brentq's δτ ≲ 1e−12·τm, far below; 1e−9 leaves room for Newton's eps·‖Ji‖/|Δ′| floor) and
    ω_c = its Im s to 1e−9 relative (Newton to 1e−13, brentq's ω to 1e−12)."""
    # the candidate's own array is compared (not a copy), so that a failure names it
    w = omega_c if isinstance(omega_c, np.ndarray) else np.array([float(omega_c)])
    s = np.asarray(roots)
    top = s[np.argmin(np.abs(s - 1j * float(w.ravel()[0])))]
    return [check("36×36: |Re s| of the pseudospectral root at τm", abs(top.real), 1e-9,
                  "Newton-polished root; Re s ≈ (dRe s/dτ ≈ 5 1/s²)·δτ with δτ ≲ 1e-12·τm"),
            compare("36×36: ω_c vs Im s of the pseudospectral root at τm",
                    w, np.array([top.imag]), 1e-9,
                    "Newton-polished root (1e-13) vs brentq-refined ω (1e-12 relative)",
                    rel=True)]


# ---- the task ---------------------------------------------------------------------------------
@task("15.1", kind="independent implementation",
      reference="closed-form margins (scalar, second-order, block-diagonal) and the spectral "
                "abscissa of a Chebyshev pseudospectral discretisation of the DDE generator "
                "(Breda–Maset–Vermiglio) on a seeded rank-deficient 36×36 system; on the trunk "
                "(normal, hypo 32.1°, hyper 84.1°, 200 N): the pseudospectral rightmost root at "
                "0.99/1.01·τm and at τm, and the nonlinear delay simulation at 0.99·τm")
def outputs_15_1(ctx) -> dict[str, np.ndarray]:
    out = {}
    out["scalar_tau_m"] = np.array([tdinvest([[a]], [[b]]).tau_m for a, b in SCALAR])
    out["scalar_omega_c"] = np.array([tdinvest([[a]], [[b]]).omega_c for a, b in SCALAR])
    out["scalar_delay_independent"] = np.array(
        [math.isinf(tdinvest([[a]], [[b]]).tau_m) for a, b in ((-1.0, -1.0), (-2.0, 1.0))],
        dtype=float)
    sec = [tdinvest(*second_order(*p)) for p in SECOND]
    out["second_tau_m"] = np.array([r.tau_m for r in sec])
    out["block_tau_m"] = np.array([tdinvest(*block_diagonal(BLOCKS)).tau_m])
    r36 = ctx.memo(("15.1", "tdinvest36"), lambda: tdinvest(*trunk_like_delay_system()))
    out["sys36_tau_m"] = np.array([r36.tau_m])
    out["sys36_omega_c"] = np.array([r36.omega_c])
    out.update({"model_" + k: v for k, v in model_outputs_15_1(ctx).items()})
    return out


@outputs_15_1.checks
def checks_15_1(ctx, out) -> list:
    res = closed_form_checks(out)
    # pseudospectral, 36×36
    Ji, Jd = trunk_like_delay_system()
    tm = float(out["sys36_tau_m"][0])
    if not sys36_usable(tm):
        res.append(check_bool("36×36: τm usable for the pseudospectral checks (finite, 1 ms…10 s)",
                              False, detail=f"τm = {tm!r} s: the pseudospectral checks not run"))
        res.extend(model_checks_15_1(ctx, {k[6:]: v for k, v in out.items()
                                           if k.startswith("model_")}))
        return res
    a_lo = spectral_abscissa(Ji, Jd, 0.99 * tm, N=24)
    a_hi = spectral_abscissa(Ji, Jd, 1.01 * tm, N=24)
    res.append(check_bool("36×36: pseudospectral abscissa < 0 at 0.99·τm and > 0 at 1.01·τm",
                          a_lo < 0 < a_hi,
                          detail=f"α(0.99τm) = {a_lo:.3e}, α(1.01τm) = {a_hi:.3e} 1/s (N = 24)"))
    s = rightmost_roots(Ji, Jd, tm, N=24, k=4, refine=True)
    res += sys36_root_checks(s, out["sys36_omega_c"])
    # the trunk model part
    res.extend(model_checks_15_1(ctx, {k[6:]: v for k, v in out.items() if k.startswith("model_")}))
    return res
