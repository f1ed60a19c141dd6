"""Delay margin (Chen's method: tdfmax / tdfind / tdinvest, docs/model.md §9) on linear delay systems
with known answers, and against an independent pseudospectral eigenvalue computation.

Closed forms are derived in docs/delay_analysis.md ("Delay analysis" section).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from spine_ref.base.errors import SpineRefInputError
from spine_ref.analysis.tdfind import tdfind, unit_circle_moduli
from spine_ref.analysis.tdfmax import tdfmax
from spine_ref.analysis.tdinvest import (STATUS_DELAY_INDEPENDENT, STATUS_MARGIN, STATUS_UNSTABLE_0,
                                tdinvest)
from verification_tasks.references.closed_form_delay import (BLOCKS, block_diagonal, scalar_margin,
                                                         second_order, second_order_crossings)
from verification_tasks.references.linear_dde_exact import trunk_like_delay_system
from verification_tasks.references.pseudospectral import rightmost_roots, spectral_abscissa

pytestmark = [pytest.mark.task_15]

EPS = np.finfo(float).eps
# Refined crossings: brentq stops at ~4·eps relative in ω; |μ| − 1 carries a few eps of
# round-off (r×r eigenvalues of an O(1)-conditioned matrix), which moves the root by
# eps/|d|μ|/dω|·… — for the O(1) cases below |ω·d|μ|/dω| ≥ 0.1, so ≤ 1e2·eps relative.
# 1e-12 relative leaves a further factor ~50 for θ = angle(λ) and τ = θ/ω.
REL_TOL = 1e-12


# --------------------------------------------------------------------------------------------
# closed forms
def rank_deficient_36(seed: int = 1, n2: int = 18, r: int = 8):
    return trunk_like_delay_system(seed, n2, r)


# --------------------------------------------------------------------------------------------
# scalar
SCALAR_MARGIN_CASES = [(-1.0, -2.0), (0.0, -1.0), (0.5, -1.0), (-3.0, -3.5), (2.0, -10.0),
                       (-0.1, -0.2)]


@pytest.mark.parametrize("a,b", SCALAR_MARGIN_CASES)
def test_scalar_margin_matches_closed_form(a, b):
    tau_m, w = scalar_margin(a, b)
    res = tdinvest([[a]], [[b]])
    assert res.status == STATUS_MARGIN
    assert res.tau_m == pytest.approx(tau_m, rel=REL_TOL)
    assert res.omega_c == pytest.approx(w, rel=REL_TOL)
    assert len(res.crossings) == 1  # one crossing frequency; the others are τ + 2πk/ω
    c = res.crossings[0]
    assert c.direction == +1        # a scalar retarded DDE always crosses to the right
    np.testing.assert_allclose(c.taus(2), tau_m + 2 * math.pi / w * np.arange(3), rtol=REL_TOL)


@pytest.mark.parametrize("a,b", [(-1.0, -1.0), (-2.0, 1.0), (-2.0, -0.5), (-1.0, 0.0)])
def test_scalar_delay_independent(a, b):
    res = tdinvest([[a]], [[b]])
    assert res.status == STATUS_DELAY_INDEPENDENT
    assert res.tau_m == math.inf and not res.below_reflex_limit
    assert res.crossings == ()


@pytest.mark.parametrize("a,b", [(1.0, -0.5), (0.5, 0.0), (1.0, -1.0)])
def test_scalar_unstable_at_zero_delay(a, b):
    res = tdinvest([[a]], [[b]])
    assert res.status == STATUS_UNSTABLE_0
    assert res.tau_m == 0.0 and res.below_reflex_limit


def test_zero_root_limit_reported_by_tdfind():
    # a + b = 0: s = 0 is a root for every delay (λ = 1 at ω = 0)
    cr = tdfind([[1.0]], [[-1.0]], omega_max=2.0)
    assert cr[0].omega == 0.0 and cr[0].tau == 0.0


def test_below_reflex_limit():
    tau_m, _ = scalar_margin(-1.0, -50.0)
    assert tau_m < 0.06
    res = tdinvest([[-1.0]], [[-50.0]])
    assert res.tau_m == pytest.approx(tau_m, rel=REL_TOL) and res.below_reflex_limit
    res2 = tdinvest([[-1.0]], [[-50.0]], tau_min_reflex=0.01)
    assert not res2.below_reflex_limit


@settings(max_examples=60, deadline=None)
@given(a=st.floats(-5, 5), b=st.floats(-5, 5))
def test_scalar_property(a, b):
    # keep away from the borders |b| = |a| (ω → 0, τm → ∞) and a + b = 0 (zero root)
    assume(abs(abs(b) - abs(a)) > 1e-2 and abs(a + b) > 1e-2)
    res = tdinvest([[a]], [[b]])
    if a + b > 0:
        assert res.status == STATUS_UNSTABLE_0
    elif abs(b) <= -a:
        assert res.status == STATUS_DELAY_INDEPENDENT
    else:
        tau_m, w = scalar_margin(a, b)
        assert res.status == STATUS_MARGIN
        # ω ≥ ~0.14 here, so |ω d|μ|/dω| = ω²/b² ≥ 8e-4: round-off 1e3 larger than REL_TOL's case
        assert res.tau_m == pytest.approx(tau_m, rel=1e-9)
        assert res.omega_c == pytest.approx(w, rel=1e-9)


def test_tdfmax_bound_is_attained_for_pure_delay():
    # ẋ = −β x(t − τ): crossing at ω = β = ‖Ji‖ + ‖Jd‖ exactly (the bound is tight)
    beta = 2.0
    assert tdfmax([[0.0]], [[-beta]]) == pytest.approx(beta, rel=4 * EPS)
    res = tdinvest([[0.0]], [[-beta]])
    assert res.omega_c == pytest.approx(beta, rel=REL_TOL)
    assert res.tau_m == pytest.approx(math.pi / 2 / beta, rel=REL_TOL)


@pytest.mark.parametrize("seed", range(5))
def test_tdfmax_bounds_every_crossing(seed):
    Ji, Jd = rank_deficient_36(seed)
    wmax = tdfmax(Ji, Jd)
    # any root on the imaginary axis must satisfy σ_min(jωI − Ji − Jd e^{−jθ}) = 0; check the
    # found crossings stay below the bound and that a wider sweep finds nothing new
    wide = tdfind(Ji, Jd, 3 * wmax, n_grid=6000)
    assert wide and all(c.omega <= wmax for c in wide)


# --------------------------------------------------------------------------------------------
# second order
# (2, 1, 3): c² = 4k, Ji is defective (double eigenvalue −1), the modal sweep is skipped
SECOND_ORDER_CASES = [(0.5, 1.0, 2.0), (1.0, 4.0, 10.0), (0.2, 1.0, 0.5), (0.1, 2.0, 1.0),
                      (2.0, 1.0, 3.0)]


@pytest.mark.parametrize("c,k,g", SECOND_ORDER_CASES)
def test_second_order_crossings(c, k, g):
    Ji, Jd = second_order(c, k, g)
    expected = second_order_crossings(c, k, g)
    assert expected, "case must have a crossing"
    res = tdinvest(Ji, Jd)
    assert res.status == STATUS_MARGIN
    got = sorted((x.omega, x.tau) for x in res.crossings)
    assert len(got) == len(expected)
    np.testing.assert_allclose(np.array(got), np.array(expected), rtol=REL_TOL)
    assert res.tau_m == pytest.approx(min(t for _, t in expected), rel=REL_TOL)


def test_second_order_stability_switch_directions():
    # (c, k, g) = (0.2, 1, 0.5): two crossing frequencies; the higher one destabilises, the
    # lower one re-stabilises (classic stability switch)
    Ji, Jd = second_order(0.2, 1.0, 0.5)
    cr = sorted(tdinvest(Ji, Jd).crossings, key=lambda x: x.omega)
    assert [x.direction for x in cr] == [-1, +1]
    # and the derivative agrees in sign with the pseudospectral roots moved by ±1e-4 s
    for x in cr:
        # the root through jω is not the rightmost one at the re-stabilising crossing:
        # follow the root nearest jω
        roots_lo = rightmost_roots(Ji, Jd, x.tau * (1 - 1e-4), N=24, k=None, refine=False)
        roots_hi = rightmost_roots(Ji, Jd, x.tau * (1 + 1e-4), N=24, k=None, refine=False)
        s_lo = roots_lo[np.argmin(abs(roots_lo - 1j * x.omega))]
        s_hi = roots_hi[np.argmin(abs(roots_hi - 1j * x.omega))]
        assert np.sign(s_hi.real - s_lo.real) == x.direction
        # central difference of Re s over ±1e-4·τ: O((1e-4 τ)²·|d³s/dτ³|) ≪ 1e-3 relative
        assert (s_hi.real - s_lo.real) / (2e-4 * x.tau) == pytest.approx(x.dsdtau.real, rel=1e-3)


def test_two_crossings_in_one_cell_found_by_refinement():
    # (c, k) = (0.2, 1), g² = 0.0396 + 9e-8: the two crossing frequencies ω² = 0.98 ∓ 3e-4 differ
    # by 3.0e-4 rad/s, less than the uniform grid spacing ω_max/2000 ≈ 8e-4, so both sit in one
    # coarse cell with no sign change of |μ| − 1 (verified: near_tol = 0 finds none). The
    # slope-gated near-miss rule (default) must still re-sweep that cell and find both.
    g = math.sqrt(0.0396 + 9e-8)
    Ji, Jd = second_order(0.2, 1.0, g)
    wmax = 1.01 * tdfmax(Ji, Jd)
    assert [c for c in tdfind(Ji, Jd, wmax, near_tol=0.0) if c.omega > 0] == []
    expected = second_order_crossings(0.2, 1.0, g)
    got = sorted((x.omega, x.tau) for x in tdfind(Ji, Jd, wmax) if x.omega > 0)
    assert len(got) == 2
    np.testing.assert_allclose(np.array(got), np.array(expected), rtol=REL_TOL)


@pytest.mark.parametrize("case", ["36", "switch", "two-in-one-cell"])
def test_slope_gated_refinement_equals_plain_rule(case):
    # the slope gate (near_slope_factor = 4) and the norm-bound skip only save work: the crossings
    # must be those of the plain rule (every near cell re-swept, near_slope_factor=None)
    if case == "36":
        Ji, Jd = rank_deficient_36()
    elif case == "switch":
        Ji, Jd = second_order(0.2, 1.0, 0.5)
    else:
        Ji, Jd = second_order(0.2, 1.0, math.sqrt(0.0396 + 9e-8))
    wmax = 1.01 * tdfmax(Ji, Jd)
    a = [(c.omega, c.tau) for c in tdfind(Ji, Jd, wmax)]
    b = [(c.omega, c.tau) for c in tdfind(Ji, Jd, wmax, near_slope_factor=None)]
    assert len(a) == len(b) > 0
    # same brackets refined by the same brentq: equal to the brentq tolerance (REL_TOL)
    np.testing.assert_allclose(np.array(a), np.array(b), rtol=REL_TOL)


def test_norm_bound_skip_is_an_upper_bound():
    # b(ω) = min(‖K‖_F, ‖K‖_1, ‖K‖_∞) ≥ spectral radius of K: where the sweep skips the
    # eigenvalues, the exact largest |μ| must not exceed the returned value (1e-12: round-off of
    # the modal K, cond(P)·eps·|μ| with cond(P) ≤ 1e2 here)
    from spine_ref.analysis.tdfind import _Sweep, frequency_grid

    Ji, Jd = rank_deficient_36()
    sw = _Sweep(Ji, Jd, "reduced", 36 * EPS)
    w = frequency_grid(1.01 * tdfmax(Ji, Jd), 400)
    m, skipped = sw.moduli_sweep(w, skip_below=0.95)
    assert skipped.any() and (~skipped).any()
    exact = sw.moduli(w)
    assert np.all(exact[skipped, 0] <= m[skipped, 0] * (1 + 1e-12))
    assert np.all(m[skipped] < 0.95)
    np.testing.assert_allclose(m[~skipped], exact[~skipped], rtol=1e-9, atol=1e-12)


# --------------------------------------------------------------------------------------------
# block diagonal
def test_block_diagonal_margin_is_min_of_blocks():
    blocks = BLOCKS  # last: delay-independent
    Ji, Jd = block_diagonal(blocks)
    per_block = [tdinvest(A, B).tau_m for A, B in blocks]
    res = tdinvest(Ji, Jd)
    assert res.tau_m == pytest.approx(min(per_block), rel=REL_TOL)
    # analytic: scalar (−1, −2) margin 1.2092; second-order (0.5, 1, 2) margin 0.2580
    assert res.tau_m == pytest.approx(second_order_crossings(0.5, 1.0, 2.0)[0][1], rel=REL_TOL)
    assert len(res.crossings) == 2


def test_jd_zero_is_delay_independent():
    A = -np.eye(36) + 0.1 * np.random.default_rng(0).standard_normal((36, 36))
    assert np.max(np.linalg.eigvals(A).real) < 0
    res = tdinvest(A, np.zeros((36, 36)))
    assert res.status == STATUS_DELAY_INDEPENDENT


# --------------------------------------------------------------------------------------------
# 36×36 rank-deficient, against the pseudospectral reference
@pytest.fixture(scope="module")
def big():
    Ji, Jd = rank_deficient_36()
    assert np.linalg.matrix_rank(Jd) == 8
    return Ji, Jd, tdinvest(Ji, Jd)


def test_36_margin_found(big):
    Ji, Jd, res = big
    assert res.status == STATUS_MARGIN and 0 < res.tau_m < math.inf
    assert res.alpha0 < 0


@pytest.mark.parametrize("factor,sign", [(0.99, -1), pytest.param(1.01, +1, marks=pytest.mark.slow)])
def test_36_pseudospectral_abscissa_changes_sign(big, factor, sign):
    Ji, Jd, res = big
    # N = 24: the rightmost roots have |s|·τ ≈ ω_c·τm ≈ 0.2, resolved by a degree-24
    # polynomial to ~1e-12 (checked against N = 48 in test_36_pseudospectral_converged);
    # |α(1 ± 0.01)| ≈ 4e-3 1/s is 1e9 times larger.
    alpha = spectral_abscissa(Ji, Jd, factor * res.tau_m, N=24)
    assert np.sign(alpha) == sign


def test_36_pseudospectral_root_on_axis_at_margin(big):
    Ji, Jd, res = big
    s = rightmost_roots(Ji, Jd, res.tau_m, N=24, k=4, refine=True)
    top = s[np.argmin(abs(s - 1j * res.omega_c))]
    # Newton-polished root: its real part is dRe(s)/dτ·δτ with δτ ≲ 1e-12·τm (REL_TOL) and
    # dRe/dτ = crossing.dsdtau ≈ 5 1/s²; allow 1e-9 1/s
    assert abs(top.real) < 1e-9
    assert top.imag == pytest.approx(res.omega_c, rel=1e-9)


@pytest.mark.parametrize("N,factor", [(12, 0.99), pytest.param(12, 1.25, marks=pytest.mark.slow),
                                      pytest.param(24, 1.01, marks=pytest.mark.slow)])
def test_36_reduced_generator_gives_the_full_rightmost_roots(big, N, factor):
    """The reduced generator (history of Jd's 18 nonzero rows only, issue 10) against the full
    n(N+1) one, both by dense eigvals: the 10 rightmost roots agree (sorted, measured ≤ 5e−12;
    1e−10 allows eigenvalue round-off eps·‖A‖·cond ≈ 1e−16·2e3·1e2 with margin), and the guard
    that falls back to the full matrix is not what made them agree."""
    from verification_tasks.references.pseudospectral import reduced_generator_matrix

    from spine_ref.analysis.optimize import BlasThreads

    Ji, Jd, res = big
    tau = factor * res.tau_m
    with BlasThreads(1):       # the dense 468/900-state eigvals: threads only slow them down
        red = rightmost_roots(Ji, Jd, tau, N=N, k=10)
        full = rightmost_roots(Ji, Jd, tau, N=N, k=10, reduce=False)
    key = lambda z: z[np.lexsort((z.imag, np.round(z.real, 8)))]  # noqa: E731
    np.testing.assert_allclose(key(red), key(full), rtol=0, atol=1e-10)
    A, sig = reduced_generator_matrix(Ji, Jd, tau, N)
    assert A.shape == (36 + 18 * N,) * 2
    assert red[-1].real > sig + 0.1 * abs(sig)            # the reduced matrix was used


def test_reduced_generator_spectrum_is_the_full_one_minus_sigma():
    """spec(A_full) = spec(A_red) ∪ (n − r)·N eigenvalues of Σ = spec((2/τ)D[1:, 1:]) (module
    docstring of references.pseudospectral), on a random 6-state system with 2 zero rows of Jd
    at N = 8: every reduced eigenvalue is a full one, and the full ones left over number
    (n − r)·N and lie in Re ≤ max Re Σ (to the eigenvalue round-off of the defective Σ
    copies, ≲ eps^(1/(n−r)) relative ≈ 1e−4·|Σ|: allow 1 % of |max Re Σ|)."""
    from verification_tasks.references.pseudospectral import (generator_matrix,
                                                             reduced_generator_matrix)

    rng = np.random.default_rng(3)
    n, N, tau = 6, 8, 0.7
    Ji = rng.standard_normal((n, n))
    Jd = rng.standard_normal((n, n))
    Jd[[1, 4]] = 0.0
    ef = np.linalg.eigvals(generator_matrix(Ji, Jd, tau, N))
    A, sig = reduced_generator_matrix(Ji, Jd, tau, N)
    er = np.linalg.eigvals(A)
    assert A.shape == (n + 4 * N,) * 2
    left = list(ef)
    for e in er:                       # greedy matching, nearest first
        j = int(np.argmin(np.abs(np.array(left) - e)))
        assert abs(left[j] - e) <= 1e-8 * max(1.0, abs(e))
        left.pop(j)
    assert len(left) == 2 * N
    assert max(z.real for z in left) <= sig + 0.01 * abs(sig)


@pytest.mark.slow  # default run: test_36_pseudospectral_root_on_axis_at_margin (same reference, one resolution)
def test_36_pseudospectral_converged(big):
    Ji, Jd, res = big
    a24 = rightmost_roots(Ji, Jd, 1.01 * res.tau_m, N=24, k=2)
    a48 = rightmost_roots(Ji, Jd, 1.01 * res.tau_m, N=48, k=2)
    # the two rightmost roots are a conjugate pair whose order LAPACK does not fix (it changes with
    # the BLAS thread count): compare them as a set, sorted by imaginary part (conjugates differ in its sign)
    key = lambda z: np.argsort(np.imag(z), kind="stable")  # noqa: E731
    a24, a48 = np.asarray(a24), np.asarray(a48)
    np.testing.assert_allclose(a24[key(a24)], a48[key(a48)], atol=1e-9)


def test_36_generalized_method_agrees(big):
    Ji, Jd, res = big
    res_g = tdinvest(Ji, Jd, method="generalized", n_grid=1500)
    assert res_g.tau_m == pytest.approx(res.tau_m, rel=1e-10)


def test_modal_sweep_matches_solve(big):
    from spine_ref.analysis.tdfind import _Sweep, frequency_grid

    Ji, Jd, res = big
    sw = _Sweep(Ji, Jd, "reduced", 36 * EPS)
    assert sw.modal is not None
    w = frequency_grid(res.omega_max, 400)
    # modal error ~ cond(P)·eps·|μ|; cond(P) of this Ji ≈ 10–100, |μ| ≤ 1e3 near poles
    np.testing.assert_allclose(sw.moduli_sweep(w), sw.moduli(w), rtol=1e-9, atol=1e-12)


def test_36_crossings_have_unit_modulus_eigenvalue(big):
    Ji, Jd, res = big
    for c in res.crossings:
        m = unit_circle_moduli(Ji, Jd, [c.omega])[0]
        assert np.min(np.abs(m - 1)) < 1e-12
        # and s = jω is a root at τ = c.tau: Δ(jω) = jωI − Ji − Jd e^{−jωτ} is singular
        D = 1j * c.omega * np.eye(36) - Ji - Jd * np.exp(-1j * c.omega * c.tau)
        sv = np.linalg.svd(D, compute_uv=False)
        assert sv[-1] / sv[0] < 1e-12


# --------------------------------------------------------------------------------------------
# input errors
@pytest.mark.parametrize("Ji,Jd,name", [
    (np.zeros((2, 3)), np.zeros((2, 3)), "Ji"),
    (np.zeros((2, 2)), np.zeros((3, 3)), "Jd"),
    (np.array([[np.nan, 0], [0, 1]]), np.zeros((2, 2)), "Ji"),
    (np.zeros((2, 2)), np.array([[0, np.inf], [0, 1]]), "Jd"),
    ("abc", np.zeros((2, 2)), "Ji"),
])
def test_bad_input_raises_naming_argument(Ji, Jd, name):
    with pytest.raises(SpineRefInputError, match=f"'{name}'"):
        tdinvest(Ji, Jd)


# --------------------------------------------------------------------------------------------
# Gershgorin-certified sweep (tdfind(certify=True), the default): signs exact, crossings equal
def _family(seed, m=400, r=12, cross=True, lone=False):
    """K(ω_i) = V(ω)·diag(μ(ω))·V(ω)⁻¹ on a smooth path: moduli drift slowly, the first one
    passes through the unit circle (cross) or stays at 1 − 1e-7 (lone: the trunk's
    quasi-static mode), V a smooth perturbation of a random well-conditioned matrix."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, m)
    base = rng.uniform(0.2, 0.8, r) * np.exp(2j * np.pi * rng.uniform(size=r))
    drift = rng.uniform(-0.1, 0.1, r)
    mods = np.abs(base)[None, :] + drift[None, :] * s[:, None]
    if cross:
        mods[:, 0] = 0.9 + 0.2 * s                     # through |μ| = 1 at s = 0.5
    if lone:
        mods[:, 1] = 1.0 - 1e-7
    mu = mods * np.exp(1j * (np.angle(base)[None, :] + 0.3 * s[:, None]))
    V0 = rng.normal(size=(r, r)) + 1j * rng.normal(size=(r, r)) + 3 * np.eye(r)
    dV = rng.normal(size=(r, r))
    V = V0[None] + 0.2 * s[:, None, None] * dV[None]
    return V @ (mu[:, :, None] * np.linalg.inv(V)), mu


@pytest.mark.parametrize("seed,cross,lone", [(0, True, False), (1, False, True), (2, True, True),
                                             (3, False, False)])
def test_certified_moduli_signs_exact(seed, cross, lone):
    from spine_ref.analysis.tdfind import certified_moduli

    K, mu = _family(seed, cross=cross, lone=lone)
    exact = -np.sort(-np.abs(mu), axis=1)             # the moduli the family was built from
    got = certified_moduli(K)
    # the sign of every sorted |μ| − 1 is the certificate's claim: it must hold at every point
    np.testing.assert_array_equal(np.sign(got - 1.0), np.sign(exact - 1.0))
    # the anchors (every ANCHOR_STRIDE-th matrix) carry eig's own moduli: round-off of an
    # eigenvalue of a cond(V) ≈ 10 matrix, ≤ 1e2·cond·eps ≈ 1e-12
    from spine_ref.analysis.tdfind import ANCHOR_STRIDE
    np.testing.assert_allclose(got[::ANCHOR_STRIDE], exact[::ANCHOR_STRIDE], atol=1e-12)
    # the computed eigenvalue of the lone mode: to the fixed point's step (≤ 1e-6 of its
    # distance 1e-7) plus round-off of the similarity (cond V·eps ≈ 1e-14)
    if lone:
        k = np.argmin(np.abs(exact - (1.0 - 1e-7)), axis=1)
        rows = np.arange(K.shape[0])
        assert np.max(np.abs(got[rows, k] - exact[rows, k])) < 1e-12


def test_certified_moduli_falls_back_to_eigvals_near_the_circle(monkeypatch):
    # where a disc meets the circle and is not isolated (two moduli at 1 ± 1e-9, close in angle)
    # nothing is certified: those matrices must get numpy's eigvals
    import spine_ref.analysis.tdfind as tf

    K, mu = _family(4, cross=False)
    r = K.shape[-1]
    mu = mu.copy()
    mu[:, 0] = (1 + 1e-9) * np.exp(0.1j)
    mu[:, 1] = (1 - 1e-9) * np.exp(0.1j + 1e-6j)
    # eigenvectors that turn fast along the path: between anchors T = V_a⁻¹·K·V_a is far from
    # diagonal (off-diagonals ≫ 1e-9), so those discs meet the circle and overlap each other
    rng = np.random.default_rng(5)
    s = np.linspace(0.0, 1.0, K.shape[0])[:, None, None]
    V = np.eye(r) + 0.3 * rng.normal(size=(r, r)) + 2.0 * s * rng.normal(size=(r, r))
    K = V @ (mu[:, :, None] * np.linalg.inv(V))
    calls = []
    real = np.linalg.eigvals
    monkeypatch.setattr(tf.np.linalg, "eigvals", lambda A: calls.append(A.shape) or real(A))
    got = tf.certified_moduli(K)
    assert calls and calls[-1][0] > 0
    # The sign is exact only where the moduli are resolvable in double precision at all. K is
    # formed in floating point (V·diag(μ)·V⁻¹: ‖δK‖ ≲ 4r·eps·cond(V)·max|μ|) and eigvals is
    # backward stable (‖δK‖ ≲ 4r·eps·‖K‖), so by Bauer–Fike the eigenvalues of the K we hold and
    # those eigvals returns lie within cond(V)·(those two) of μ. Where |μ| is closer to the circle
    # than that, neither μ's sign nor any double-precision method's is the truth (with numpy
    # 2.4.6 row 152, cond(V) = 2.4e4, lands the 1 + 1e-9 eigenvalue inside), so the sign is
    # asserted where the bound resolves it — most rows — and nowhere else.
    eps = np.finfo(float).eps
    condV = np.linalg.cond(V)
    bound = condV * 4 * r * eps * (condV * np.abs(mu).max(axis=1) + np.linalg.norm(K, 2, axis=(1, 2)))
    ref = -np.sort(-np.abs(mu), axis=1)
    resolved = np.abs(ref - 1.0) > bound[:, None]
    assert resolved[:, :2].mean() > 0.1, "too few resolvable points: the test would check nothing"
    np.testing.assert_array_equal(np.sign(got - 1.0)[resolved], np.sign(ref - 1.0)[resolved])


def _analytic_case(case):
    """(Ji, Jd) of the analytic sweep cases: the rank-deficient 36-state pair, a second-order
    switch, two crossings in one grid cell, the block-diagonal system."""
    if case == "36":
        return rank_deficient_36()
    if case == "switch":
        return second_order(0.2, 1.0, 0.5)
    if case == "two-in-one-cell":
        return second_order(0.2, 1.0, math.sqrt(0.0396 + 9e-8))
    return block_diagonal(BLOCKS)


@pytest.mark.parametrize("case", ["36", "switch", "two-in-one-cell", "block"])
def test_certified_sweep_finds_the_same_crossings(case):
    # the certificate only saves eigenvalue computations: the crossings must be those of the
    # eigvals-everywhere sweep, to the brentq tolerance
    Ji, Jd = _analytic_case(case)
    wmax = 1.01 * tdfmax(Ji, Jd)
    a = [(c.omega, c.tau) for c in tdfind(Ji, Jd, wmax, certify=True)]
    b = [(c.omega, c.tau) for c in tdfind(Ji, Jd, wmax, certify=False)]
    assert len(a) == len(b) > 0
    np.testing.assert_allclose(np.array(a), np.array(b), rtol=REL_TOL)


def test_certified_moduli_lone_disc_overlapping_another_is_not_trusted(monkeypatch):
    # One disc meets the circle (|μ| = 1 − 1e-3) and overlaps a neighbour that is itself clear of
    # the circle: the pair's component holds two eigenvalues anywhere in the union, so the
    # fixed point inside the lone disc must not be used — those matrices get numpy's eigvals.
    # Built exactly: even matrices diagonal (the anchors, eigenvectors I), odd ones
    # D + ε·(1 − I) with Gershgorin radius ε(r − 1) = 0.01: disc 1 at 1 − 1e-3 meets the circle,
    # disc 2 at 0.985 (distance 0.015 > 0.01) does not, and the two overlap (0.014 < 0.02).
    import spine_ref.analysis.tdfind as tf

    r, m = 6, 4 * tf.ANCHOR_STRIDE
    D = np.diag([1 - 1e-3, 0.985, 0.3, 0.3j, -0.3, -0.3j]).astype(complex)
    eps = 0.01 / (r - 1)
    K = np.array([D + (i % 2) * eps * (np.ones((r, r)) - np.eye(r)) for i in range(m)])
    calls, fixed = [], []
    real = np.linalg.eigvals
    monkeypatch.setattr(tf.np.linalg, "eigvals", lambda A: calls.append(A.shape[0]) or real(A))
    iso = tf._isolated_eigenvalue
    monkeypatch.setattr(tf, "_isolated_eigenvalue",
                        lambda T, *a, **k: fixed.append(T.shape[0]) or iso(T, *a, **k))
    got = tf.certified_moduli(K)
    assert not fixed                                # the fixed point was never asked
    assert calls and calls[-1] == m // 2            # every odd matrix went to eigvals
    exact = -np.sort(-np.abs(real(K)), axis=1)
    np.testing.assert_array_equal(np.sign(got - 1.0), np.sign(exact - 1.0))


def test_singular_band_is_round_off_narrow_at_a_simple_crossing_and_wide_near_a_double_one():
    """verification_tasks.group15.singular_band, the derived tolerance of 15.1's ω_c check: at a
    simple, well-separated crossing (x' = −x − 2x(t − τ) ⊕ a stable mode; ω = √3, ωτ = 2π/3 in
    closed form) the band where Δ(jω) is singular to n·eps is round-off narrow; at a crossing
    ω → 0 (a near-double pair ±jω, ω = 1e−6 rad/s, built to be a root) it is orders wider."""
    from verification_tasks.group15 import singular_band
    w = math.sqrt(3.0)
    tau = 2 * math.pi / 3 / w
    Ji = np.diag([-1.0, -5.0])
    Jd = np.diag([-2.0, 0.0])
    assert singular_band(Ji, Jd, tau, w) < 1e-12
    # scalar a + b e^{-jωτ} = jω with a = −b·cos(ωτ), tiny ω: b = 1, ωτ = 1e-6·0.05 → quasi-static
    wq, tq = 1e-6, 0.05
    b = -wq / math.sin(wq * tq)            # from jω = a + b·e^{−jωτ}: imaginary part
    a = -b * math.cos(wq * tq)             # real part
    Jiq, Jdq = np.diag([a, -5.0]), np.diag([b, 0.0])
    D = 1j * wq * np.eye(2) - Jiq - Jdq * np.exp(-1j * wq * tq)
    assert abs(np.linalg.svd(D, compute_uv=False)[-1]) < 1e-12      # (wq, tq) is a root
    assert singular_band(Jiq, Jdq, tq, wq) > 1e3 * singular_band(Ji, Jd, tau, w) + 1e-9


# --------------------------------------------------------------------------------------------
# the modal pre-screen (tdfind(prescreen=True), the default since issue 28): the norm bound β(ω)
# without forming K, and the low-band certificate (_LowBand). Same grid, exact signs at every
# grid point, same brentq refinement on the exact K: the crossings must be those of the certified
# sweep alone (prescreen=False) and of eigvals everywhere (certify=False), to brentq's tolerance.
def _crossings(Ji, Jd, **kw):
    return [(c.omega, c.tau) for c in tdfind(Ji, Jd, 1.01 * tdfmax(Ji, Jd), **kw)]


def _assert_same(a, b, allow_none=False):
    assert len(a) == len(b) and (allow_none or len(a) > 0)
    if a:
        np.testing.assert_allclose(np.array(a), np.array(b), rtol=REL_TOL)


@pytest.mark.parametrize("case", ["36", "switch", "two-in-one-cell", "block"])
def test_prescreen_finds_the_same_crossings(case):
    Ji, Jd = _analytic_case(case)
    # (certify=False on the same cases: test_certified_sweep_finds_the_same_crossings)
    _assert_same(_crossings(Ji, Jd), _crossings(Ji, Jd, prescreen=False))


#: (Ji, Jd) of the thesis trunk at task 12.2's golden α* (the delay analysis's own input, not an
#: optimiser's output), and hard variants of it at the same α*: low damping (b = 0.2, b = 0), no
#: disc stiffness (readings "spec" with disc_model "off"), high reflex gains (Gp = 100, with
#: Gd = 5), muscle stiffness q = 2 and q = 200 with b = 0.2. Ji + Jd need not be Hurwitz for
#: tdfind: the crossings are those of the pair, whatever τ = 0 says.
TRUNK_CASES = {
    "normal_200N": ("normal_58.1", 200.0, {}),
    "hypo_200N": ("hypolordosis_32.1", 200.0, {}),
    "hyper_200N": ("hyperlordosis_84.1", 200.0, {}),
    "normal_0N": ("normal_58.1", 0.0, {}),
    "low_damping_b0.2": ("normal_58.1", 200.0, {"b": 0.2}),
    "no_damping_b0": ("normal_58.1", 200.0, {"b": 0.0}),
    "discs_off": ("normal_58.1", 200.0, {"readings": "discs_off"}),
    "reflex_Gp100": ("normal_58.1", 200.0, {"Gp": 100.0}),
    "reflex_Gp100_Gd5": ("normal_58.1", 200.0, {"Gp": 100.0, "Gd": 5.0}),
    "stiffness_q2": ("normal_58.1", 200.0, {"q": 2.0}),
    "stiffness_q200_b0.2": ("normal_58.1", 200.0, {"q": 200.0, "b": 0.2}),
}
_TRUNK: dict = {}


def trunk_pair(name):
    if name not in _TRUNK:
        from pathlib import Path

        from spine_ref.model.readings import get_readings
        from spine_ref.pipeline.spine_main import (Scenario, build_problem, delay_parts,
                                                   scenario_model)
        case, load, kw = TRUNK_CASES[name]
        kw = dict(kw)
        if kw.get("readings") == "discs_off":
            kw["readings"] = get_readings("spec").with_(disc_model="off")
        sc = Scenario(case=case, load_N=load, simulate=False, **kw)
        problem, pieces = build_problem(scenario_model(sc), sc)
        golden = Path(__file__).resolve().parents[1] / "golden" / "task_12_2.npz"
        alpha = np.load(golden)[f"alpha_{case}_{load:g}N"]
        _TRUNK[name] = delay_parts(problem, pieces, alpha)
    return _TRUNK[name]


#: default run: the thesis scenario and the low-damping one; all of them (slow) against eigvals
#: at every swept point as well
TRUNK_DEFAULT = ["normal_200N", "low_damping_b0.2"]


@pytest.mark.parametrize("name", TRUNK_DEFAULT)
def test_prescreen_trunk_same_crossings_as_the_certified_sweep(name):
    Ji, Jd = trunk_pair(name)
    _assert_same(_crossings(Ji, Jd), _crossings(Ji, Jd, prescreen=False))


@pytest.mark.slow   # eigvals at every swept point: ~0.4–1.6 s per case; the default run has the above
@pytest.mark.parametrize("name", list(TRUNK_CASES))
def test_prescreen_trunk_same_crossings_as_eigvals_everywhere(name):
    Ji, Jd = trunk_pair(name)
    a = _crossings(Ji, Jd)      # q = 200, b = 0.2 has none: delay-independent at this α*
    _assert_same(a, _crossings(Ji, Jd, certify=False), allow_none=True)
    _assert_same(a, _crossings(Ji, Jd, prescreen=False), allow_none=True)
    assert tdinvest(Ji, Jd).tau_m == tdinvest(Ji, Jd, prescreen=False).tau_m


def _band_and_exact(name, omegas=None):
    """The low-band certificate of a trunk pair and the solve-based moduli (eigvals of the exact
    K) at its grid points (or at ``omegas``)."""
    from spine_ref.analysis.tdfind import _Sweep, frequency_grid
    Ji, Jd = trunk_pair(name)
    sw = _Sweep(Ji, Jd, "reduced", 36 * EPS, prescreen=True)
    band = sw.low_band()
    assert band is not None
    if omegas is None:   # every third grid point of the band (the check's cost is eigvals')
        grid = frequency_grid(1.01 * tdfmax(Ji, Jd), 4000)
        omegas = grid[grid <= band.omega_b][::3]
    return sw, band, omegas, sw.moduli(omegas)


def _wrong_signs(vals, ok, exact):
    """Points the certificate claims (ok) whose sign of some sorted |μ| − 1 is wrong."""
    return ok & np.any(np.sign(vals - 1.0) != np.sign(exact - 1.0), axis=1)


@pytest.mark.parametrize("name", ["low_damping_b0.2",
                                  pytest.param("normal_200N", marks=pytest.mark.slow),
                                  pytest.param("hyper_200N", marks=pytest.mark.slow),
                                  pytest.param("discs_off", marks=pytest.mark.slow),
                                  pytest.param("reflex_Gp100_Gd5", marks=pytest.mark.slow)])
def test_low_band_signs_exact_and_distance_a_lower_bound(name):
    # every point the certificate takes: the signs of the sorted |μ| − 1 are those of the exact
    # moduli, and the distance it claims from the circle is at most the true one (each
    # eigenvalue lies in some disc, no nearer the circle than that disc). It takes most of the
    # low band (the trunk's quasi-static mode |μ| = 1 + 2e-7 over ten decades).
    _, band, w, exact = _band_and_exact(name)
    vals, ok = band.moduli(w)
    assert ok.mean() > 0.25
    assert not _wrong_signs(vals, ok, exact).any()
    claimed = np.min(np.abs(vals[ok] - 1.0), axis=1)
    true = np.min(np.abs(exact[ok] - 1.0), axis=1)
    assert np.all(claimed <= true)


_CROSSINGS: dict = {}


def _near(name, lo, hi):
    """401 frequencies within ±2 % of the one crossing of trunk pair ``name`` in (lo, hi)."""
    if name not in _CROSSINGS:
        Ji, Jd = trunk_pair(name)
        _CROSSINGS[name] = [x.omega for x in tdfind(Ji, Jd, 1.01 * tdfmax(Ji, Jd))]
    c = [w for w in _CROSSINGS[name] if lo < w < hi]
    assert len(c) == 1
    return np.linspace(c[0] * (1 - 2e-2), c[0] * (1 + 2e-2), 401)


def test_low_band_near_miss_band_bound_tenfold_smaller(monkeypatch):
    # the band's bound on the entries off row and column k (ω·B1) loosened tenfold: on the
    # low-damping trunk near its crossing at 1.19 rad/s the certificate then claims wrong signs
    # at many points, of moduli far from round-off (|μ| − 1 beyond 1e-6); the real one none
    import spine_ref.analysis.tdfind as tf
    sw, band, _, _ = _band_and_exact("low_damping_b0.2", np.array([1e-3]))
    w = _near("low_damping_b0.2", 0.5, band.omega_b)
    exact = sw.moduli(w)
    vals, ok = band.moduli(w)
    assert not _wrong_signs(vals, ok, exact).any()
    init = tf._LowBand.__init__
    monkeypatch.setattr(tf._LowBand, "__init__",
                        lambda self, ev, XW, ZV, k, T0, B1, Rt, wb:
                        init(self, ev, XW, ZV, k, T0, B1 / 10, Rt, wb))
    loose = tf._LowBand.build(*sw.modal)
    vals, ok = loose.moduli(w)
    wrong = _wrong_signs(vals, ok, exact)
    assert wrong.sum() > 10
    assert np.max(np.min(np.abs(exact[wrong] - 1.0), axis=1)) > 1e-6


def test_low_band_near_miss_radii_tenfold_smaller(monkeypatch):
    # the scaled discs' radii (_scaled_discs) tenfold smaller: near the quasi-static crossing of the
    # low-damping trunk (1.7e-3 rad/s) the certificate then claims |μ| > 1 where the exact modulus
    # is below 1 — by 3e-11…3e-10, which the double-precision reference resolves: at three of
    # these points mpmath's eigenvalues of the same modal K at 40 digits agree with it to 3e-13
    # (slow test below); the real certificate takes none of them
    import spine_ref.analysis.tdfind as tf
    sw, band, _, _ = _band_and_exact("low_damping_b0.2", np.array([1e-3]))
    w = _near("low_damping_b0.2", 1e-4, 1e-2)
    exact = sw.moduli(w)
    vals, ok = band.moduli(w)
    assert ok.sum() > 200 and not _wrong_signs(vals, ok, exact).any()
    real = tf._scaled_discs
    monkeypatch.setattr(tf, "_scaled_discs", lambda *a: tuple(x / 10 for x in real(*a)))
    vals, ok = band.moduli(w)
    wrong = _wrong_signs(vals, ok, exact)
    assert wrong.sum() >= 5
    assert np.sum(np.min(np.abs(exact[wrong] - 1.0), axis=1) > 2e-11) >= 5


@pytest.mark.slow   # mpmath's 18×18 eigenvalues at 40 digits: ~5 s per point
def test_low_band_near_miss_reference_confirmed_by_mpmath(monkeypatch):
    import mpmath as mp
    import spine_ref.analysis.tdfind as tf
    sw, band, _, _ = _band_and_exact("low_damping_b0.2", np.array([1e-3]))
    w = _near("low_damping_b0.2", 1e-4, 1e-2)
    exact = sw.moduli(w)
    real = tf._scaled_discs
    monkeypatch.setattr(tf, "_scaled_discs", lambda *a: tuple(x / 10 for x in real(*a)))
    vals, ok = band.moduli(w)
    wrong = np.flatnonzero(_wrong_signs(vals, ok, exact))
    ev, W, Z = sw.modal
    mp.mp.dps = 40
    for i in wrong[np.argsort(-np.min(np.abs(exact[wrong] - 1.0), axis=1))][:3]:
        K = sum((mp.matrix(W[:, n].tolist()) * mp.matrix([Z[n].tolist()]))
                / (1j * mp.mpf(w[i]) - mp.mpc(ev[n])) for n in range(ev.size))
        mods = sorted((abs(x) for x in mp.eig(K, left=False, right=False)), reverse=True)
        g = np.array([float(m - 1) for m in mods])
        np.testing.assert_array_equal(np.sign(g), np.sign(exact[i] - 1.0))
        assert np.any(np.sign(g) != np.sign(vals[i] - 1.0))


def test_modal_norm_bound_is_an_upper_bound():
    # β(ω) = Σ_n ‖w_n‖‖z_n‖/|jω − e_n| ≥ ‖K(ω)‖₂ ≥ max|μ| at every point of the trunk's grid
    # (1e-9 relative: the modal K against the solve-based one, cond(P)·eps ≈ 2e3·eps, times the
    # eigenvalue's condition ≤ 1e4), and the pre-screen skips with it (β < 0.95). β is a proven
    # inequality (the triangle inequality on the rank-one terms), not a tolerance: it exceeds
    # max|μ| by 10²–10⁵ where it skips, so no tenfold error of it is observable here; the decision
    # it feeds is the existing comparison with 1 − near_tol (the tests of the norm-bound skip).
    from spine_ref.analysis.tdfind import _Sweep, frequency_grid
    Ji, Jd = trunk_pair("low_damping_b0.2")
    sw = _Sweep(Ji, Jd, "reduced", 36 * EPS, prescreen=True)
    w = frequency_grid(1.01 * tdfmax(Ji, Jd), 400)
    beta = sw.norm_bound(w)
    top = sw.moduli(w)[:, 0]
    assert np.all(top <= beta * (1 + 1e-9))
    assert np.any(beta < 0.95)
