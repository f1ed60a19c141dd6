"""Near misses of the oracle's bands that the slow-marked tests of tests/test_oracle_issue25.py
were the only ones to see (issue 30, last round): 15.1's singular band, first-order crossing
bands, τm band, pseudospectral bracket, root and ω_c/Δ-singular tolerances; the max Re λ band of
15.1 and 12.2 (twins' spread + LAPACK's κ term) and 12.2's "stable" check; 12.4's secondary checks;
16.1's pipeline bands (the D bound of the stated solver tolerances, the envelope slope's band).

Each band builder is called on a small system whose answer is known without the code under test:
the block-diagonal delay system diag(ẋ = −x − 2x(t − τ), ẋ = −c·x) (its crossing in closed form,
verification_tasks/references/closed_form_delay.py, its derivatives by the implicit function
theorem written out here), an upper-triangular 2×2 whose eigenvalue condition number is
√(1 + k²/(λ1 − λ2)²), 12.4's error model fed with errors of a known power law, and 16.1's D of a
two-state pure exponential (D ∝ e^(−rt) exactly). The correct
answer sits inside (0.5×) and a wrong one just outside (2×) each tolerance, written out here from
its stated derivation — a band loosened tenfold, a term dropped, a floor or a condition number's
power changed goes red. No task is run (≈ 0.1 s of CPU for the file).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from verification_tasks import group12 as g12
from verification_tasks import group15 as g15
from verification_tasks import group16 as g16
from verification_tasks.references.closed_form_delay import block_diagonal, scalar_margin

EPS = np.finfo(float).eps
CTOL = 1e-6
MARGIN = 1e-6
A, B = -1.0, -2.0           # the crossing block ẋ = a x + b x(t − τ)
C_BIG = 1e6                 # the stable block ẋ = −c x: sets σmax of Δ(jω) (≈ c)


def _system(c=C_BIG):
    return block_diagonal([(np.array([[A]]), np.array([[B]])),
                           (np.array([[-c]]), np.array([[0.0]]))])


def _scalar_parts(tau, omega):
    """Implicit function theorem on s − a − b·e^(−sτ) = 0 at s = jω, written out:
    c = 1 + bτ·e^(−sτ) (∂/∂s), ∂s/∂τ = −b s e^(−sτ)/c, ∂s/∂a = 1/c."""
    s = 1j * omega
    e = np.exp(-s * tau)
    c = 1 + B * tau * e
    return c, -B * s * e / c


TM, WC = scalar_margin(A, B)          # 1.2092 s, √3 rad/s


def _approx(x, rel):
    """pytest.approx relative only: its default abs = 1e−12 would swallow bands of 1e−11."""
    return pytest.approx(x, rel=rel, abs=0.0)


# ============================================================================== singular band
@pytest.mark.parametrize("c", [1e4, 1e6])
def test_singular_band_is_n_eps_sigma_max_over_the_slope(c):
    """σmin/σmax ≤ n·eps around the crossing: σmin = |Δ11(jω')| ≈ ω·f·|1 + bτe^(−jωτ)| (the
    crossing block's slope in ω), σmax ≈ √(ω² + c²) (the stable block), so f = n·eps·σmax/(ω·|c|)
    with n = 2. A floor n²·eps (4 eps) doubles it, a floor 10× loose multiplies it by 10."""
    Ji, Jd = _system(c)
    cc, _ = _scalar_parts(TM, WC)
    expect = 2 * EPS * math.hypot(WC, c) / (WC * abs(cc))
    f = g15.singular_band(Ji, Jd, TM, WC)
    assert abs(f / expect - 1) < 0.05, (f, expect)


# ============================================================================== first-order bands
def test_crossing_sensitivity_of_the_scalar_crossing_is_the_implicit_function_theorem():
    """Scalar ẋ = a x + b x(t − τ), row error Ei = e on a only: ds = e/|c| (worst sign), the
    crossing moves by band_tau = |ds|/|Re ∂s/∂τ|, band_omega = |ds| + |∂s/∂τ|·band_tau; and
    band_tau covers the closed form's own ∂τm/∂a·e (τm = arccos(−a/b)/√(b² − a²))."""
    e = 1e-8
    cc, ds_tau = _scalar_parts(TM, WC)
    sens = g15.crossing_sensitivity(np.array([[A]]), np.array([[B]]), TM, WC,
                                    np.array([e]), np.array([0.0]))
    ds = e / abs(cc)
    band_tau = ds / abs(ds_tau.real)
    assert sens["band_tau"] == _approx(band_tau, rel=1e-9)
    assert sens["band_omega"] == _approx(ds + abs(ds_tau) * band_tau, rel=1e-9)
    assert sens["dre_dtau"] == _approx(ds_tau.real, rel=1e-9)
    h = 1e-6
    dtau_da = (scalar_margin(A + h, B)[0] - scalar_margin(A - h, B)[0]) / (2 * h)
    assert abs(dtau_da) * e <= sens["band_tau"] <= 2 * abs(dtau_da) * e


def test_crossing_sensitivity_weights_rows_by_the_left_null_vector():
    """Non-normal 2×2 Ji = [[a, k], [0, c2]], Jd = [[b, 0], [0, 0]]: the right null vector at the
    crossing is e1, the left one has w2 = conj(k/(jω − c2))·w1 ≠ 0. An error in row 2 only moves
    the crossing through J[1, 0] (column 1 = v); the first-order band must equal that move, found
    here by solving det Δ(jω; τ) = 0 of the perturbed matrix for (ω, τ) directly. Rows and columns
    swapped (|v|·E) gives 0."""
    k, c2 = 3.0, -5.0
    Ji = np.array([[A, k], [0.0, c2]])
    Jd = np.array([[B, 0.0], [0.0, 0.0]])

    def crossing(d):
        J = Ji + np.array([[0.0, 0.0], [d, 0.0]])

        def eq(p):
            w, t = p
            D = 1j * w * np.eye(2) - J - Jd * np.exp(-1j * w * t)
            det = D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]
            return [det.real, det.imag]
        return fsolve(eq, [WC, TM], xtol=1e-12)
    h = 1e-6
    dtau = (crossing(h)[1] - crossing(-h)[1]) / (2 * h)
    e = 1e-9
    sens = g15.crossing_sensitivity(Ji, Jd, TM, WC, np.array([0.0, e]), np.zeros(2))
    # the bound is |ds|/|Re ∂s/∂τ| (|Re ds| ≤ |ds|): at least the true move, within its phase
    assert abs(dtau) * e <= sens["band_tau"] * (1 + 1e-6)
    assert sens["band_tau"] <= 3 * abs(dtau) * e, (sens["band_tau"], dtau * e)


# ============================================================================== τm band, bracket
def test_tau_band_is_four_spreads_plus_brentq():
    assert g15.tau_band(1e-4, 0.1) == _approx(4e-4 + 1e-10, rel=1e-12)
    assert g15.tau_band(0.0, 2.0) == _approx(2e-9, rel=1e-12)
    assert g15.tau_band(math.nan, 2.0) == math.inf


@pytest.mark.parametrize("band_t, tr, f", [(1e-6, 1.0, 0.01), (0.01, 1.0, 0.02),
                                            (0.3, 1.0, 0.5)])
def test_bracket_factor_floor_and_cap(band_t, tr, f):
    """f = min(50 %, max(1 %, 2·band/τm)): the floor, the middle and the cap."""
    assert g15.bracket_factor(band_t, tr) == _approx(f, rel=1e-12)


# ============================================================================== crossing_checks
E_ROW = np.array([1e-9, 1e-9])
SPREAD_T, SPREAD_W = 1e-6 * TM, 1e-6 * WC


def _checks(tm, wc, c=C_BIG):
    Ji, Jd = _system(c)
    res, _ = g15.crossing_checks("x", "here", Ji, Jd, E_ROW, E_ROW, tm, wc, TM, WC,
                                 SPREAD_T, SPREAD_W)
    return {r.name.split(": ", 1)[1][:12]: r for r in res}


def _bands():
    """The bands of the closed-form crossing, written out from their stated derivations."""
    _, ds_tau = _scalar_parts(TM, WC)
    band_t = 4 * SPREAD_T + 1e-9 * TM
    band_w = 4 * SPREAD_W + abs(ds_tau) * band_t
    return ds_tau, band_t, band_w


def test_crossing_checks_tolerances_written_out():
    """Each tolerance of crossing_checks on the closed-form crossing: τm band 4·spread + 1e−9·τm;
    |Re s| ≤ |Re ∂s/∂τ|·band + 1e−9; ω_c to max(1e−3, singular band) + band_ω/ω; Δ singular to
    1e−12 + (√n‖E_i + E_d‖ + (1 + τ‖Jd‖)band_ω + ω‖Jd‖band_τ)/σmax, σmax = √(ω² + c²)."""
    ds_tau, band_t, band_w = _bands()
    got = _checks(TM, WC)
    assert all(r.passed for r in got.values()), [(k, r.error, r.tol) for k, r in got.items()]
    assert got["τm vs the re"].tol == _approx(band_t, rel=1e-12)
    assert got["|Re s| of th"].tol == _approx(abs(ds_tau.real) * band_t + 1e-9, rel=1e-9)
    assert got["ω_c vs Im s "].tol == _approx(1e-3 + band_w / WC, rel=1e-9)
    dJ = math.sqrt(2) * float(np.linalg.norm(2 * E_ROW))
    tol_s = 1e-12 + (dJ + (1 + TM * abs(B)) * band_w + WC * abs(B) * band_t) / math.hypot(WC, C_BIG)
    assert got["Δ(jω_c) = jω"].tol == _approx(tol_s, rel=1e-6)


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_crossing_checks_tau_near_miss(times, ok):
    """A candidate τm off by times × its band: inside, every check passes (the root is off the
    axis by |Re ∂s/∂τ|·δτ, inside |Re s|'s tolerance); just outside, the τm check fails."""
    _, band_t, _ = _bands()
    got = _checks(TM + times * band_t, WC)
    assert got["τm vs the re"].passed is ok
    if ok:
        assert all(r.passed for r in got.values()), [(k, r.error, r.tol) for k, r in got.items()]


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_crossing_checks_omega_near_miss(times, ok):
    """ω_c off by times × its relative tolerance (1e−3 floor + band_ω/ω): the ω_c check."""
    _, _, band_w = _bands()
    got = _checks(TM, WC * (1 + times * (1e-3 + band_w / WC)), c=1e8)
    assert got["delay-margin"].passed
    assert got["ω_c vs Im s "].passed is ok


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_crossing_checks_singular_near_miss(times, ok):
    """ω_c moved so that σmin/σmax = times × the Δ-singular tolerance: σmin ≈ |c|·δω
    (the crossing block's slope), σmax = √(ω² + c²)."""
    cc, _ = _scalar_parts(TM, WC)
    tol_s = _checks(TM, WC)["Δ(jω_c) = jω"].tol
    dw = times * tol_s * math.hypot(WC, C_BIG) / abs(cc)
    assert _checks(TM, WC + dw)["Δ(jω_c) = jω"].passed is ok


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_crossing_checks_bracket_near_miss(times, ok):
    """A candidate τm too small by times × the bracket's 1 % floor (its band is far below): at
    (1 + f)·τm the rightmost root must be unstable — at 2 × f it is still stable and the bracket
    check fails. (c = 1e8: Δ(jω_c) stays singular to the sanity gate's 1e−8 at 2 % off.)"""
    got = _checks(TM * (1 - times * 0.01), WC, c=1e8)
    assert got["delay-margin"].passed
    assert got["pseudospectr"].passed is ok


# ============================================================================== max Re λ band
LAM1, LAM2, K_TRI = -1.0, -2.0, 1e6
DELTA = 1e-3


def _tri():
    return np.array([[LAM1, K_TRI], [0.0, LAM2]])


def _tri_band():
    """κ of λ1 of [[λ1, k], [0, λ2]] = √(1 + k²/(λ1 − λ2)²) (left vector (1, k/(λ1 − λ2)), right
    e1); ‖J‖₂ from the 2×2 formula σ² = (F ± √(F² − 4 det²))/2, F = ‖J‖_F²; the twin with
    J[0, 0] + δ has max Re λ = λ1 + δ exactly (triangular): spread δ."""
    kappa = math.sqrt(1 + K_TRI ** 2 / (LAM1 - LAM2) ** 2)
    F = LAM1 ** 2 + LAM2 ** 2 + K_TRI ** 2
    det = LAM1 * LAM2
    n2 = math.sqrt((F + math.sqrt(F * F - 4 * det * det)) / 2)
    return 4 * DELTA + kappa * 64 * EPS * n2


def test_twin_spread_band_known_condition_number():
    J = _tri()
    twin = J + np.array([[DELTA, 0.0], [0.0, 0.0]])
    mre, band = g12.twin_spread_band(J, [twin, J.copy()])
    assert mre == LAM1
    assert band == _approx(_tri_band(), rel=1e-9)


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_max_re_check_near_miss(times, ok):
    band = _tri_band()
    c = g15.max_re_check("x", "here", LAM1 + times * band, LAM1, band, 1.0)
    assert c.passed is ok


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_12_2_stable_check_near_miss(times, ok):
    """12.2's "stable": max Re λ + margin ≤ ctol + band; max Re λ = −margin + times·(ctol + band)
    (band ≫ ctol and band ≪ ctol both probed: each term must be there)."""
    for band in (_tri_band(), 1e-9):
        c = g12.stable_check("x", -MARGIN + times * (CTOL + band), band, 1.0)
        assert c.passed is ok, (band, c.error, c.tol)


# ============================================================================== 12.4
FD = g12.FD_STEP_RAD
STEPS = [FD * f for f in g12.FD_FACTORS]
C_TRUNC, FMAG = 3.0, 1e-2          # truncation δ·3 and round-off 8·eps·1e−2/δ of similar size


def _secondary(err_legacy=None, p=1.0, ref_err=None, damp_off=0.0):
    errs = [C_TRUNC * s ** p / STEPS[0] ** (p - 1) for s in STEPS]
    predicted = errs[0] * FD / STEPS[0] + 8 * EPS * FMAG / FD
    err_legacy = predicted if err_legacy is None else err_legacy * predicted
    ref_err = 1e-3 * err_legacy if ref_err is None else ref_err * err_legacy
    damp = np.array([[-2.0, 0.5], [0.5, -4.0]])
    damp_c4 = damp.copy()
    damp_c4[1, 0] += damp_off * 4.0
    return g12.jacobian_secondary_checks(err_legacy, errs, STEPS, FMAG, ref_err, 1.0, damp_c4,
                                         damp), predicted


def test_12_4_secondary_tolerances_written_out():
    """2 × (truncation fitted at the largest step + 8·eps·max|θ̈|/δ); slope 1 ± 0.1; 1e−2·error;
    1e−9·max|damp| (= 4)."""
    res, predicted = _secondary()
    assert all(c.passed for c in res)
    assert predicted == _approx(C_TRUNC * FD + 8 * EPS * FMAG / FD, rel=1e-12)
    assert res[0].tol == _approx(2 * predicted, rel=1e-12)
    assert res[1].error == pytest.approx(0.0, abs=1e-9) and res[1].tol == 0.1
    assert res[3].tol == _approx(4e-9, rel=1e-12)


@pytest.mark.parametrize("times, ok", [(1.9, True), (2.1, False)])
def test_12_4_forward_vs_central4_near_miss(times, ok):
    assert _secondary(err_legacy=times)[0][0].passed is ok


@pytest.mark.parametrize("p, ok", [(1.09, True), (1.11, False), (0.91, True), (0.89, False)])
def test_12_4_slope_near_miss(p, ok):
    assert _secondary(p=p)[0][1].passed is ok


@pytest.mark.parametrize("times, ok", [(0.5e-2, True), (2e-2, False)])
def test_12_4_central4_self_consistency_near_miss(times, ok):
    assert _secondary(ref_err=times)[0][2].passed is ok


@pytest.mark.parametrize("times, ok", [(0.5e-9, True), (2e-9, False)])
def test_12_4_damping_block_near_miss(times, ok):
    assert _secondary(damp_off=times)[0][3].passed is ok


# ============================================================================== 16.1 pipeline
R_DECAY, AMPS = 0.3, np.array([2e-3, -5e-4])
T_PIPE = np.linspace(0.0, 20.0, 201)


def _pipe_reference():
    """dev = A·e^(−rt) for two states: each time mean m_i = A_i·M (M the trapezoid mean of
    e^(−rt), written out), so D = ‖dev/|m|‖ = √2·e^(−rt)/M exactly — a pure exponential of slope
    −r. The bound (docs/model.md §10 propagated): e = 10·(1e−12 + 1e−8·max|dev|) per state,
    b = e·√(Σ_i (1/|m_i| + |dev_i|/m_i²)²) + 1e−12·max D."""
    dev = AMPS[:, None] * np.exp(-R_DECAY * T_PIPE)[None, :]
    x = np.exp(-R_DECAY * T_PIPE)
    M = float(np.sum(0.5 * (x[1:] + x[:-1]) * np.diff(T_PIPE)) / 20.0)
    D = math.sqrt(2) * x / M
    m = np.abs(AMPS) * M
    e = 10 * (1e-12 + 1e-8 * float(np.abs(AMPS).max()))
    b = e * np.sqrt(np.sum((1 / m[:, None] + np.abs(dev) / m[:, None] ** 2) ** 2, axis=0)) \
        + 1e-12 * D.max()
    return dev, D, b


def _pipe_slope_band(D, b):
    """The envelope: 8 windows of 2.5 s, the first 3 skipped; D falls, so each window's maximum is
    its first sample, t = 2.5·k (k = 3…7); band = Σ|(t_i − t̄)/Σ(t − t̄)²|·b_i/D_i."""
    idx = [25 * k for k in range(3, 8)]
    ti = T_PIPE[idx]
    c = ti - ti.mean()
    return float(np.sum(np.abs(c / (c @ c)) * b[idx] / D[idx]))


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_16_1_pipeline_D_near_miss(times, ok):
    dev, D, b = _pipe_reference()
    res = g16.pipeline_band_checks("p: ", -1, T_PIPE, D + times * b, -R_DECAY, dev)
    assert res[0].error == _approx(times, rel=1e-6)
    assert res[0].passed is ok


@pytest.mark.parametrize("times, ok", [(0.5, True), (2.0, False)])
def test_16_1_pipeline_slope_near_miss(times, ok):
    """The reference slope is −r exactly; the candidate's off by times × the written-out band."""
    dev, D, b = _pipe_reference()
    band = _pipe_slope_band(D, b)
    assert band < R_DECAY                          # the trend is determined: D falls
    res = g16.pipeline_band_checks("p: ", -1, T_PIPE, D, -R_DECAY + times * band, dev)
    assert res[1].tol == _approx(band, rel=1e-6)
    assert res[1].passed is ok
    assert len(res) == 3 and res[2].passed          # the sign check: still falling


def test_16_1_pipeline_sign_check():
    """A determined falling D reported with a rising slope fails the sign check."""
    dev, D, _ = _pipe_reference()
    assert not g16.pipeline_band_checks("p: ", -1, T_PIPE, D, R_DECAY, dev)[2].passed
