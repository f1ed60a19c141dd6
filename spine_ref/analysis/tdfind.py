"""Locate the imaginary-axis crossings of a linear delay system (Chen's frequency sweep).

Ports ``tdfind.m`` (docs/model.md §9). For ``ẋ = Ji·x(t) + Jd·x(t − τ)`` a characteristic root lies at
s = jω for delay τ exactly when the generalised eigenproblem

    (jω·I − Ji)·X = λ·Jd·X                                                        (Chen)

has an eigenvalue on the unit circle, λ = e^{−jθ}; then τ = θ/ω (+ 2πk/ω, k = 0, 1, …).

Implementation (derivation in ``docs/delay_analysis.md``):

* ``method="reduced"`` (default). With μ = 1/λ the problem is μ·X = (jωI − Ji)⁻¹·Jd·X. Factor
  the (often singular) Jd = L·R by a rank-revealing SVD (L: n×r, R: r×n, r = rank Jd). The
  non-zero μ of the n×n matrix (jωI − Ji)⁻¹·L·R equal the eigenvalues of the r×r matrix
  K(ω) = R·(jωI − Ji)⁻¹·L; the zero μ are exactly the infinite λ of the pencil, so dropping them
  is automatic. All grid frequencies are done in one batched ``numpy.linalg.solve`` + ``eigvals``.
* ``method="generalized"``: ``scipy.linalg.eig(jωI − Ji, Jd, homogeneous_eigvals=True)`` per
  frequency, infinite λ (β ≈ 0) dropped — the literal MATLAB-style form, slower; kept as a cross
  check.

Where a certificate gives the sign of every |μ|_(k) − 1 at a swept point exactly, the point's
eigenvalues are not computed (docs/delay_analysis.md, "Cheaper sweep points"): the norm bounds,
the Gershgorin-certified sweep (:func:`certified_moduli`) and, first (``prescreen``, issue 28),
the modal norm bound without K and the low-band certificate (:class:`_LowBand`).

Crossings are detected as sign changes of g_k(ω) = |μ|_(k) − 1, where |μ|_(k) is the k-th
largest modulus (a continuous function of ω, so no eigenvalue branch matching is needed), and
each one is refined by ``scipy.optimize.brentq`` on that continuous function; cells where some
g_k comes close to 0 without a sign change are subdivided once (catches two crossings inside one
cell and near-tangencies).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import brentq

from spine_ref.analysis.tdfmax import validate_pair

__all__ = ["Crossing", "tdfind", "frequency_grid", "unit_circle_moduli"]

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Crossing:
    """One imaginary-axis crossing s = ±jω of a characteristic root.

    omega : rad/s, crossing frequency (0.0 for the "zero root" case, Ji + Jd singular).
    theta : rad in [0, 2π): λ = e^{−jθ}; θ = 0 only if jω is an eigenvalue of Ji + Jd.
    tau : s, the smallest delay of the family θ/ω + k·period, k = 0, 1, … (0 for a zero root).
    period : s, 2π/ω (inf for ω = 0).
    lam : complex, the unit-modulus eigenvalue λ of (jωI − Ji)X = λ·Jd·X at the refined ω.
    residual : | |λ| − 1 | at the refined ω (brentq converges to ~1e-12 relative in ω).
    direction : +1 if the root moves into Re s > 0 as τ increases through tau, −1 if it moves
        into Re s < 0, 0 if undetermined. The sign is the same for every member of the family
        (Cooke & van den Driessche 1986).
    dsdtau : complex ds/dτ at the crossing (from the left/right null vectors of
        Δ(s) = sI − Ji − Jd·e^{−sτ}); nan if Δ's null space is not simple.
    """

    omega: float
    theta: float
    tau: float
    period: float
    lam: complex
    residual: float
    direction: int
    dsdtau: complex

    def taus(self, k_max: int = 3) -> np.ndarray:
        """The delays tau + k·period, k = 0 … k_max (s)."""
        if not math.isfinite(self.period):
            return np.array([self.tau])
        return self.tau + self.period * np.arange(k_max + 1)


def frequency_grid(omega_max: float, n_grid: int, decades: float = 16.0) -> np.ndarray:
    """Sweep grid on (0, ω_max]: the sorted union of n_grid/2 geometric points from
    ω_max·10^(−decades) and n_grid/2 uniform points up to ω_max (rad/s). The geometric half
    resolves low-frequency crossings with constant relative resolution, the uniform half keeps
    the absolute spacing bounded near ω_max.

    16 decades: a posture the optimiser leaves exactly on its stability margin has a quasi-static
    mode (real root λ0 ≈ −margin ≈ −1e−6 1/s) that crosses the imaginary axis at a *tiny* frequency
    when the delayed reflex stiffness outweighs the damping (ω_c ≈ sqrt(|λ0|·c/m) ~ 1e−3 rad/s for
    the trunk, found with the pseudospectral reference); with ω_max ~ 1e6 rad/s the sweep must reach
    far below 1e−2 rad/s. A log grid costs nothing per extra decade."""
    if not (omega_max > 0 and math.isfinite(omega_max)):
        return np.zeros(0)
    n_log = max(n_grid // 2, 2)
    n_lin = max(n_grid - n_log, 2)
    w_log = np.geomspace(omega_max * 10.0 ** (-decades), omega_max, n_log)
    w_lin = np.linspace(omega_max / n_lin, omega_max, n_lin)
    return np.unique(np.concatenate([w_log, w_lin]))


class _Sweep:
    """The reduced (r×r) or generalised eigenproblem at given frequencies."""

    def __init__(self, Ji: np.ndarray, Jd: np.ndarray, method: str, rank_rtol: float,
                 prescreen: bool = False):
        self.Ji, self.Jd, self.method = Ji, Jd, method
        self.n = Ji.shape[0]
        U, S, Vh = np.linalg.svd(Jd)
        smax = S[0] if S.size else 0.0
        tol = rank_rtol * max(smax, 0.0)
        self.r = int(np.sum(S > tol)) if smax > 0 else 0
        self.L = U[:, : self.r].astype(complex)                    # (n, r)
        self.R = (S[: self.r, None] * Vh[: self.r]).astype(complex)  # (r, n)
        self.I = np.eye(self.n)
        # modal form for the coarse sweep: Ji = P·diag(ev)·P⁻¹ ⇒
        # K(ω) = (R P)·diag(1/(jω − ev))·(P⁻¹ L), O(m·r²·n) for all m frequencies at once.
        # Used only when P is well conditioned (error ~ cond(P)·eps in |μ|, ≤ 1e-10 here);
        # crossings are always refined with the exact solve-based K(ω).
        self.modal = None
        if method == "reduced" and self.r > 0:
            ev, P = np.linalg.eig(Ji)
            if np.linalg.cond(P) <= 1e6:
                Pinv = np.linalg.inv(P)
                self.modal = (ev, self.R @ P, Pinv @ self.L)
        # the modal pre-screen of the certified sweep (tdfind(prescreen=True)): a norm bound
        # without forming K, and the low-frequency band certificate (_LowBand)
        self.prescreen = bool(prescreen) and self.modal is not None
        self._band: _LowBand | None | bool = False          # built on first use

    def mu(self, omegas: np.ndarray) -> np.ndarray:
        """Non-zero eigenvalues μ = 1/λ at each frequency, shape (len(omegas), r)."""
        omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
        if self.r == 0:
            return np.zeros((omegas.size, 0), complex)
        if self.method == "generalized":
            return np.array([self._mu_generalized(w) for w in omegas])
        K = self._K(omegas)                                        # (m, r, r)
        return np.linalg.eigvals(K)

    def _mu_generalized(self, w: float) -> np.ndarray:
        ab = scipy.linalg.eigvals(1j * w * self.I - self.Ji, self.Jd.astype(complex),
                                  homogeneous_eigvals=True)
        alpha, beta = ab[0], ab[1]
        # λ = α/β; infinite λ (β ≈ 0 relative to α) are the null space of Jd: μ = β/α = 0.
        # Keep the r largest |μ| so the branch count equals rank Jd, as in the reduced form.
        with np.errstate(divide="ignore", invalid="ignore"):
            mu = np.where(np.abs(alpha) > 0, beta / np.where(alpha == 0, 1, alpha), np.inf)
        order = np.argsort(-np.abs(mu))
        return mu[order[: self.r]]

    def moduli(self, omegas) -> np.ndarray:
        """Sorted (descending) |μ| at each frequency, shape (m, r) (exact solve-based K)."""
        return _descending(np.abs(self.mu(omegas)))

    def moduli_sweep(self, omegas, skip_below: float | None = None, certify: bool = False):
        """As :meth:`_moduli_sweep` (below); with the pre-screen (``prescreen`` and ``certify``)
        two certificates first take the points they can, at O(n) or O(n·r) per point instead of
        forming K (O(n·r²)) and its eigen-decomposition:

        * with ``skip_below``: where β(ω) = Σ_n ‖w_n‖₂‖z_n‖₂/|jω − e_n| ≥ ‖W·diag(1/(jω − e))·Z‖₂
          = ‖K(ω)‖₂ ≥ max|μ| (the modal K as a sum of rank-one terms w_n z_n/(jω − e_n); the
          triangle inequality) is below it, the point is skipped as by the norm bound of
          :meth:`_moduli_sweep`, every modulus returned as β(ω);
        * at ω ≤ ``_LowBand.omega_b``: the low-band certificate (:class:`_LowBand`), bounds with
          the exact sign of every |μ|_(k) − 1, as :func:`certified_moduli` returns.

        The other points go through :meth:`_moduli_sweep` as before (one batch)."""
        omegas = np.asarray(omegas, dtype=float)
        if not (certify and self.prescreen) or omegas.size == 0:
            return self._moduli_sweep(omegas, skip_below, certify)
        m = omegas.size
        out = np.empty((m, self.r))
        done = np.zeros(m, bool)
        skipped = np.zeros(m, bool)
        if skip_below is not None:
            beta = self.norm_bound(omegas)
            skipped = beta < skip_below
            out[skipped] = beta[skipped, None]
            done |= skipped
        band = self.low_band()
        if band is not None:
            low = np.flatnonzero(~done & (omegas <= band.omega_b))
            if low.size:
                vals, ok = band.moduli(omegas[low])
                out[low[ok]] = vals[ok]
                done[low[ok]] = True
        rest = np.flatnonzero(~done)
        if rest.size:
            res = self._moduli_sweep(omegas[rest], skip_below, certify)
            if skip_below is None:
                out[rest] = res
            else:
                out[rest], skipped[rest] = res
        return out if skip_below is None else (out, skipped)

    def norm_bound(self, omegas) -> np.ndarray:
        """β(ω) = Σ_n ‖w_n‖₂‖z_n‖₂/|jω − e_n| ≥ ‖K(ω)‖₂ (modal form), shape (m,)."""
        ev, W, Z = self.modal
        c = np.linalg.norm(W, axis=0) * np.linalg.norm(Z, axis=1)
        with np.errstate(divide="ignore"):
            return (1.0 / np.abs(1j * np.asarray(omegas, float)[:, None] - ev[None, :])) @ c

    def low_band(self) -> "_LowBand | None":
        """The low-frequency band certificate of this sweep (built once; None if it does not
        apply: no modal form, Ji singular, or K(0) not diagonalisable in double precision)."""
        if self._band is False:
            self._band = _LowBand.build(*self.modal) if self.modal is not None else None
        return self._band

    def _moduli_sweep(self, omegas, skip_below: float | None = None, certify: bool = False):
        """As :meth:`moduli`, through the modal form when available (grid bracketing only).

        ``skip_below``: where a cheap upper bound on the spectral radius of K(ω),
        b(ω) = min(‖K‖_F, ‖K‖_1, ‖K‖_∞) ≥ max|μ|, is below it, the eigenvalues are not computed
        and every modulus is returned as b(ω) (an upper bound, so the sign of |μ| − 1 is right
        whenever skip_below ≤ 1). Returns (moduli, skipped mask) when given.

        ``certify``: the eigenvalues are replaced, where a Gershgorin certificate allows, by
        bounds with the exact sign of |μ|_(k) − 1 (:func:`certified_moduli`)."""
        omegas = np.asarray(omegas, dtype=float)
        K = None
        if self.modal is not None:
            ev, W, Z = self.modal
            with np.errstate(divide="ignore", invalid="ignore"):
                d = 1.0 / (1j * omegas[:, None] - ev[None, :])          # (m, n)
            if np.all(np.isfinite(d)):
                K = np.einsum("kn,mn,nl->mkl", W, d, Z, optimize=True)
        if skip_below is None:
            if K is None and not certify:
                return self.moduli(omegas)
            if K is None:
                K = self._K(omegas)
            return certified_moduli(K) if certify else eigvals_moduli(K)
        if K is None:
            K = self._K(omegas)
        A = np.abs(K)
        bound = np.minimum(np.sqrt(np.einsum("mkl,mkl->m", A, A)),
                           np.minimum(A.sum(axis=1).max(axis=1), A.sum(axis=2).max(axis=1)))
        skip = bound < skip_below
        out = np.repeat(bound[:, None], self.r, axis=1)
        if np.any(~skip):
            out[~skip] = (certified_moduli if certify else eigvals_moduli)(K[~skip])
        return out, skip

    def _K(self, omegas) -> np.ndarray:
        """K(ω) = R (jωI − Ji)⁻¹ L by batched solves, shape (m, r, r)."""
        A = 1j * omegas[:, None, None] * self.I - self.Ji
        try:
            Y = np.linalg.solve(A, np.broadcast_to(self.L, A.shape[:1] + self.L.shape))
        except np.linalg.LinAlgError:
            Y = np.empty(A.shape[:1] + self.L.shape, complex)
            for i, w in enumerate(omegas):
                try:
                    Y[i] = np.linalg.solve(A[i], self.L)
                except np.linalg.LinAlgError:
                    w2 = w * (1 + 1e-9) + 1e-300
                    Y[i] = np.linalg.solve(1j * w2 * self.I - self.Ji, self.L)
        return self.R @ Y


def _descending(a: np.ndarray) -> np.ndarray:
    """Each row of ``a`` sorted in descending order."""
    return -np.sort(-a, axis=1)


def eigvals_moduli(K: np.ndarray) -> np.ndarray:
    """Sorted (descending) eigenvalue moduli of each K[i], (m, r, r) → (m, r), by ``eigvals``."""
    return _descending(np.abs(np.linalg.eigvals(K)))


def _nearest_circle_point(c: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """|z| of the point nearest the unit circle of each disc with centre modulus ``c`` and
    radius ``rho`` that does not meet the circle: c − ρ outside, c + ρ inside."""
    return np.where(c > 1.0, c - rho, c + rho)


#: matrices per anchor of :func:`certified_moduli` (one eigen-decomposition with vectors per
#: ANCHOR_STRIDE frequencies). Measured on the thesis trunk's 1 487 swept frequencies: 8, 16, 32
#: and 64 all certify every point; 32 was the fastest of 8–32 and leaves room for faster-moving K.
ANCHOR_STRIDE = 32


def certified_moduli(K: np.ndarray, stride: int = ANCHOR_STRIDE) -> np.ndarray:
    """Sorted (descending) moduli of the eigenvalues of each K[i] (shape (m, r, r) → (m, r)),
    exact in the sign of |μ|_(k) − 1 and otherwise bounds, at a fraction of ``eigvals``' cost.

    Every ``stride``-th matrix (the anchors) gets a full eigen-decomposition K_a = V·diag(μ)·V⁻¹;
    its moduli are returned exactly. Each other matrix K is transformed by its nearest anchor's
    X = V⁻¹: T = X·K·V, nearly diagonal because K changes little between neighbouring
    frequencies. Gershgorin's theorem applied to X·K·X⁻¹ (similar to K): every eigenvalue lies in
    a disc |z − T_kk| ≤ ρ_k (row sums of the off-diagonal |T|, or column sums), and each connected
    component of the discs holds as many eigenvalues as discs. If no disc meets the unit circle,
    each component lies wholly inside or outside it, so the number of eigenvalues outside equals
    the number of discs outside, and the sorted values returned — |T_kk| − ρ_k for a disc outside,
    |T_kk| + ρ_k for a disc inside (the disc's point nearest the circle) — have exactly the signs
    of the true sorted |μ| − 1, with |value − 1| never more than the disc allows. Matrices whose
    discs meet the circle (near a crossing) get ``eigvals``, which is backward stable only: its
    moduli lie within cond(V)·O(r·eps·‖K‖) of the true ones (Bauer–Fike), so an eigenvalue closer
    to the circle than that has no sign any double-precision method can certify (an mpmath
    certificate was tried and took minutes per trunk sweep; tests/test_delay_margin.py asserts
    the sign wherever that bound resolves it).

    Round-off: T is computed as X·K·V, not X·K·X⁻¹; with F = X·V − I (computed),
    X·K·X⁻¹ = T·(I + F)⁻¹, so the entries of the exact similar matrix differ from T by at most
    E = ‖T‖_F·‖F‖_F/(1 − ‖F‖_F) plus the products' own round-off 4·r·eps·‖X‖_F‖K‖_F‖V‖_F; each
    disc is widened by r·E (centre shift E plus (r − 1)·E in the radius). An anchor whose
    eigenvectors are numerically singular (‖F‖_F ≥ 1/2) certifies nothing."""
    K = np.asarray(K)
    m, r = K.shape[0], K.shape[-1]
    out = np.empty((m, r))
    if m <= 2 * stride or r == 0:
        if m:
            out[:] = eigvals_moduli(K)
        return out
    anchors = np.arange(0, m, stride)
    mu_a, V = np.linalg.eig(K[anchors])
    exact = np.zeros(m, bool)
    exact[anchors] = True
    out[anchors] = _descending(np.abs(mu_a))
    try:
        X = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        X = None
    rest = np.flatnonzero(~exact)
    if X is not None and rest.size:
        F = np.linalg.norm(X @ V - np.eye(r), axis=(1, 2))                  # (n_anchors,)
        nx, nv = np.linalg.norm(X, axis=(1, 2)), np.linalg.norm(V, axis=(1, 2))
        ia = np.minimum(np.rint(rest / stride).astype(int), anchors.size - 1)
        Kr = K[rest]
        T = X[ia] @ Kr @ V[ia]
        Fa = F[ia]
        eps = np.finfo(float).eps
        with np.errstate(divide="ignore", invalid="ignore"):
            E = (np.linalg.norm(T, axis=(1, 2)) * Fa / (1.0 - Fa)
                 + 4 * r * eps * nx[ia] * np.linalg.norm(Kr, axis=(1, 2)) * nv[ia])
        E = np.where(Fa < 0.5, E, np.inf)[:, None]                          # (k, 1)
        z = np.diagonal(T, axis1=1, axis2=2)                                # (k, r) centres
        c = np.abs(z)
        A = np.abs(T)
        rho_row = A.sum(axis=2) - c + r * E                                 # disc radii,
        rho_col = A.sum(axis=1) - c + r * E                                 # widened by r·E
        d = np.abs(c - 1.0)
        ok = np.zeros(rest.size, bool)
        for rho in (rho_row, rho_col):
            good = np.all(d > rho, axis=1) & ~ok
            if np.any(good):
                out[rest[good]] = _descending(_nearest_circle_point(c[good], rho[good]))
                ok |= good
        exact[rest[ok]] = True
        # one disc meets the circle but is isolated from every other disc, and all the others
        # are clear of the circle: that disc holds exactly one (simple) eigenvalue; find it by a
        # fixed point of the Schur complement and take its exact modulus (_isolated_eigenvalue).
        # Isolated: |T_kk − T_jj| > ρ_k + ρ_j for every j ≠ k (then the other components are
        # each wholly inside or outside the circle and keep their discs' signs).
        idx = np.flatnonzero(~ok & (np.sum(d <= rho_row, axis=1) == 1))
        kk = np.argmin(d[idx] - rho_row[idx], axis=1)
        rows_l = np.arange(idx.size)
        zk, rk = z[idx, kk][:, None], rho_row[idx, kk][:, None]
        gap = np.abs(z[idx] - zk) - rho_row[idx] - rk
        gap[rows_l, kk] = np.inf
        iso = np.all(gap > 0, axis=1)
        idx, kk = idx[iso], kk[iso]
        if idx.size:
            mu_k, good = _isolated_eigenvalue(T[idx], kk, rho_row[idx])
            sel = idx[good]
            vals = _nearest_circle_point(c[sel], rho_row[sel])
            vals[np.arange(sel.size), kk[good]] = np.abs(mu_k[good])
            out[rest[sel]] = _descending(vals)
            exact[rest[sel]] = True
    todo = np.flatnonzero(~exact)
    if todo.size:
        out[todo] = eigvals_moduli(K[todo])
    return out


def _isolated_eigenvalue(T, k, rho, n_iter: int = 3):
    """The one eigenvalue of each nearly diagonal T[i] inside its isolated Gershgorin disc k[i]
    (centre t = T_kk, radius rho[i, k]; isolated: it meets no other disc, so it holds exactly one
    simple eigenvalue). Fixed-point iteration on the Schur complement,
    μ ← t + uᵀ(μI − T₂₂)⁻¹v from μ₀ = t (T₂₂: T without row and column k; u, v: the rest of row
    and column k) — a contraction with rate |uᵀ(μI − T₂₂)⁻²v| ≪ 1 when the disc is isolated.
    Returns (μ, good): good where the observed rate (ratio of the last two steps) is below 1/2,
    so the remaining error is at most the last step, and that step is below 1e-6 of the
    eigenvalue's distance to the unit circle (the sign of |μ| − 1 is then exact), and μ lies in
    the disc."""
    n, r = T.shape[0], T.shape[-1]
    rows = np.arange(n)
    base = np.arange(r - 1)
    others = base[None, :] + (base[None, :] >= k[:, None])
    perm = np.concatenate([k[:, None], others], axis=1)
    P = T[rows[:, None, None], perm[:, :, None], perm[:, None, :]]
    t, u, v, T22 = P[:, 0, 0], P[:, 0, 1:], P[:, 1:, 0], P[:, 1:, 1:]
    I = np.eye(r - 1)
    mu = t.copy()
    steps = []
    with np.errstate(all="ignore"):
        for _ in range(n_iter):
            try:
                Y = np.linalg.solve(mu[:, None, None] * I - T22, v[..., None])[..., 0]
            except np.linalg.LinAlgError:
                return mu, np.zeros(n, bool)
            new = t + np.einsum("ij,ij->i", u, Y)
            steps.append(np.abs(new - mu))
            mu = new
        rate = steps[-1] / steps[-2]
    good = (np.isfinite(mu) & ((rate < 0.5) | (steps[-1] == 0))
            & (steps[-1] <= 1e-6 * np.abs(np.abs(mu) - 1.0)) & (np.abs(mu - t) <= rho[rows, k]))
    return mu, good


#: the low-band certificate (:class:`_LowBand`) covers 0 < ω ≤ LOW_BAND_FRACTION·min_n |e_n|
#: (e_n: the eigenvalues of Ji). Not a tolerance: the certificate is valid for any band whose
#: closure keeps a positive distance from every e_n; the fraction only decides where it is
#: tried (a point it cannot certify goes to the sweep as before). At 1/2 every distance is at
#: least |e_n|/2, so ω/(|e_n|·dist_n) ≤ 1/dist_n, which the round-off bound uses.
LOW_BAND_FRACTION = 0.5

#: multiple of eps in the entrywise round-off bound of :class:`_LowBand` (per unit of
#: Σ_n (|X||W|)_in (|Z||V|)_nj / dist_n): 4·(n + 2r + 4) — sums of n complex products
#: (γ_{n+2}, a factor 4 for complex arithmetic) of entries of X·W and Z·V, themselves sums of r
#: products (γ_r each) — see the class docstring.
LOW_BAND_ROUND_OFF = 4


def _scaled_discs(dk, a, dj, b, base):
    """Radii of the Gershgorin discs of G·T·G⁻¹, G = diag(1, …, γ at k, …, 1) (:class:`_LowBand`):
    disc k's γ·a, the others' base_j + b_j/γ, with γ = √(γ_lo·γ_hi), the geometric mean of
    the smallest γ that keeps every disc j clear of the circle (max_j b_j/d_j, d_j its room
    without the column-k part) and the largest that keeps disc k clear (d_k/a): when
    γ_lo < γ_hi both hold with the same relative slack. Shapes: dk, a (m,); dj, b, base (m, r−1).
    Non-finite radii where no γ exists (d ≤ 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        g_lo = np.max(b / dj, axis=1)
        g_hi = dk / a
        gam = np.where((g_lo > 0) & (g_hi > 0) & np.isfinite(g_hi), np.sqrt(g_lo * g_hi), np.nan)
        return gam * a, base + b / gam[:, None]


class _LowBand:
    """A certificate for the sign of every |μ|_(k)(ω) − 1 on a whole low-frequency band, at
    O(n·r) per frequency, without forming K(ω) — for the one eigenvalue of K near the unit
    circle over many decades (the trunk's quasi-static mode: |μ| = 1 + 2.3e−7 from 1e−10 to
    1e−3 rad/s, its crossing at 1.3e−3 rad/s), where the plain Gershgorin discs of
    :func:`certified_moduli` meet the circle and each point costs a fixed-point iteration.

    K(ω) = W·diag(d(ω))·Z, d_n = 1/(jω − e_n) (the modal form). Let K(0) = V·diag(μ0)·V⁻¹,
    X ≈ V⁻¹ (computed), and T(ω) = X·K(ω)·V = Σ_n (X w_n)(z_n V)·d_n(ω): nearly diagonal at
    low ω. k is the index of the μ0 nearest the unit circle. At a frequency ω ≤ ω_b:

    * row k and column k of T(ω) are computed exactly (O(n·r));
    * every other entry is bounded on the whole band by |T_ji(ω) − T_ji(0)| ≤ ω·B1_ji,
      B1 = |XW|·diag(1/(|e_n|·dist_n))·|ZV|, since d_n(ω) + 1/e_n = jω/(e_n(jω − e_n)) and
      |jω − e_n| ≥ dist_n, the distance of e_n from the segment j·[0, ω_b];
    * Gershgorin's discs of the diagonal similarity G·T·G⁻¹, G = diag(1, …, γ (at k), …, 1):
      disc k has centre T_kk and radius γ·Σ_{j≠k}|T_kj|; disc j ≠ k has centre T_jj and radius
      Σ_{i≠j,k}|T_ji| + |T_jk|/γ. With γ between γ_lo = max_j b_j/d_j and γ_hi = d_k/a (d: each
      disc's room to the circle without the scaled part, a and b the scaled parts) no disc meets
      the circle; then every connected component of the discs lies wholly inside or outside it,
      so the number of eigenvalues outside is the number of discs outside and the sorted values
      returned — each disc's point nearest the circle — have exactly the signs of the sorted
      |μ| − 1 (as in :func:`certified_moduli`). The scaling is what makes the band wide: the
      off-diagonal entries grow like ω, the radius of disc k like γ·ω ∝ ω², while the room is
      ||μ0_k| − 1| (the first-order move jω·(XK′(0)V)_kk of a real μ0 keeps its modulus).

    Round-off. The matrix whose eigenvalues are certified is the modal K(ω) — the object of the
    modal sweep. X·K·X⁻¹ = T·(I + F)⁻¹ with F = X·V − I, so each entry of the similar matrix is
    within E_F = ‖T‖_F·f/(1 − f) of T's (f = ‖fl(XV) − I‖_F + r·eps·‖X‖_F‖V‖_F, bounding the
    exact ‖F‖_F); and each computed entry of T (a sum of n complex products of the computed
    X·W and Z·V, each a sum of r products) is within LOW_BAND_ROUND_OFF·(n + 2r + 4)·eps·
    Σ_n (|X||W|)_in (|Z||V|)_nj/dist_n of the exact one (|d_n| ≤ 1/dist_n on the band). Every
    entry bound gets three times that (the computed row/column k, T(0), and B1 from the computed
    |XW|, |ZV|) plus E_F, with ‖T(ω)‖_F ≤ ‖T(0)‖_F + ω_b‖B1‖_F."""

    def __init__(self, ev, XW, ZV, k, T0, B1, Rt, omega_b):
        self.ev, self.XW, self.ZV, self.k = ev, XW, ZV, k
        self.omega_b = omega_b
        r = T0.shape[0]
        others = np.arange(r) != k
        self.others = others
        self.c0 = np.abs(np.diagonal(T0))                               # centres' moduli
        A0 = np.abs(T0) + Rt
        mask = np.ones((r, r), bool)
        mask[np.arange(r), np.arange(r)] = False
        mask[:, k] = False                                              # column k: per point
        # disc j ≠ k without its column-k entry: p_j + ω·q_j (centre shift + radius)
        self.p = np.diagonal(Rt) + np.where(mask, A0, 0.0).sum(axis=1)
        self.q = np.diagonal(B1) + np.where(mask, B1, 0.0).sum(axis=1)
        self.Rt_row = np.where(others, Rt[k], 0.0).sum()               # Σ_{j≠k} Rt_kj
        self.Rt_kk = Rt[k, k]
        self.Rt_col = Rt[:, k]

    @classmethod
    def build(cls, ev, W, Z) -> "_LowBand | None":
        n, r = ev.size, W.shape[0]
        if r < 2 or not np.all(np.abs(ev) > 0):
            return None
        omega_b = LOW_BAND_FRACTION * float(np.min(np.abs(ev)))
        dist = np.abs(ev - 1j * np.clip(ev.imag, 0.0, omega_b))
        if not np.all(dist > 0):
            return None
        K0 = (W * (-1.0 / ev)[None, :]) @ Z
        try:
            mu0, V = np.linalg.eig(K0)
            V = V / np.linalg.norm(V, axis=0)
            X = np.linalg.inv(V)
        except np.linalg.LinAlgError:
            return None
        eps = np.finfo(float).eps
        nx, nv = np.linalg.norm(X), np.linalg.norm(V)
        f = np.linalg.norm(X @ V - np.eye(r)) + r * eps * nx * nv
        if not (np.isfinite(f) and f < 0.5):
            return None
        XW, ZV = X @ W, Z @ V
        T0 = (XW * (-1.0 / ev)[None, :]) @ ZV
        B1 = (np.abs(XW) / (np.abs(ev) * dist)[None, :]) @ np.abs(ZV)
        G = ((np.abs(X) @ np.abs(W)) / dist[None, :]) @ (np.abs(Z) @ np.abs(V))
        R = LOW_BAND_ROUND_OFF * (n + 2 * r + 4) * eps * G
        EF = (np.linalg.norm(T0) + omega_b * np.linalg.norm(B1) + 3 * np.linalg.norm(R)) \
            * f / (1.0 - f)
        Rt = 3.0 * R + EF
        if not np.all(np.isfinite(Rt)):
            return None
        k = int(np.argmin(np.abs(np.abs(mu0) - 1.0)))
        return cls(ev, XW, ZV, k, T0, B1, Rt, omega_b)

    def moduli(self, omegas) -> tuple[np.ndarray, np.ndarray]:
        """(values (m, r), ok (m,)): where ok, the sorted (descending) values have exactly the
        signs of the sorted |μ|(ω) − 1 (each disc's point nearest the unit circle)."""
        w = np.asarray(omegas, float)
        k, others = self.k, self.others
        d = 1.0 / (1j * w[:, None] - self.ev[None, :])                  # (m, n)
        row = (d * self.XW[k][None, :]) @ self.ZV                       # (m, r): T_k·
        col = (d * self.ZV[:, k][None, :]) @ self.XW.T                  # (m, r): T_·k
        tkk = np.abs(row[:, k])
        a = np.abs(row[:, others]).sum(axis=1) + self.Rt_row            # disc k, unscaled
        dk = np.abs(tkk - 1.0) - self.Rt_kk                             # disc k's room
        base = self.p[others][None, :] + w[:, None] * self.q[others][None, :]
        c0 = self.c0[others]
        dj = np.abs(c0 - 1.0)[None, :] - base                           # discs j's room
        b = np.abs(col[:, others]) + self.Rt_col[others][None, :]      # their column-k part
        rad_k, rad_j = _scaled_discs(dk, a, dj, b, base)
        ok = ((dk > 0) & np.all(dj > 0, axis=1) & np.isfinite(rad_k)
              & (rad_k < dk) & np.all(rad_j < np.abs(c0 - 1.0)[None, :], axis=1))
        vals = np.empty((w.size, self.c0.size))
        vals[:, k] = np.where(tkk > 1.0, tkk - self.Rt_kk - rad_k, tkk + self.Rt_kk + rad_k)
        vals[:, others] = _nearest_circle_point(c0[None, :], rad_j)
        vals[~ok] = np.nan
        return _descending(vals), ok


def unit_circle_moduli(Ji, Jd, omegas, method: str = "reduced",
                       rank_rtol: float | None = None) -> np.ndarray:
    """Sorted |μ| = 1/|λ| of Chen's eigenproblem at the given frequencies, shape (m, r).
    A crossing is where one column passes through 1. For plots and tests."""
    Ji, Jd = validate_pair(Ji, Jd)
    rank_rtol = _default_rank_rtol(Ji.shape[0]) if rank_rtol is None else rank_rtol
    return _Sweep(Ji, Jd, method, rank_rtol).moduli(omegas)


def _default_rank_rtol(n: int) -> float:
    # numpy.linalg.matrix_rank's default: σ ≤ σ_max·n·eps counts as zero
    return n * np.finfo(float).eps


def _crossing_direction(Ji, Jd, omega, tau) -> complex:
    """ds/dτ at the root s = jω of det Δ(s, τ) = 0, Δ = sI − Ji − Jd·e^{−sτ}, by first-order
    perturbation of a simple eigenvalue of the nonlinear eigenproblem:
    ds/dτ = −(wᴴ ∂Δ/∂τ u)/(wᴴ ∂Δ/∂s u), ∂Δ/∂τ = s·Jd·e^{−sτ}, ∂Δ/∂s = I + τ·Jd·e^{−sτ}."""
    n = Ji.shape[0]
    s = 1j * omega
    E = Jd * np.exp(-s * tau)
    Delta = s * np.eye(n) - Ji - E
    U, S, Vh = np.linalg.svd(Delta)
    u = Vh[-1].conj()
    w = U[:, -1]
    if n > 1 and S[-2] <= 1e3 * S[-1]:
        return complex(np.nan, np.nan)  # null space not (numerically) simple
    num = w.conj() @ (s * E) @ u
    den = w.conj() @ (np.eye(n) + tau * E) @ u
    if den == 0:
        return complex(np.nan, np.nan)
    return complex(-num / den)


def tdfind(Ji, Jd, omega_max: float, n_grid: int = 4000, *, method: str = "reduced",
           rank_rtol: float | None = None, near_tol: float = 0.05, n_sub: int = 16,
           zero_tol: float | None = None, near_slope_factor: float | None = 4.0,
           certify: bool = True, prescreen: bool = True) -> list[Crossing]:
    """All imaginary-axis crossings with 0 < ω ≤ ω_max, sorted by τ.

    Port of ``tdfind.m`` (docs/model.md §9, Chen's method).

    Parameters
    ----------
    Ji, Jd : array_like, shape (n, n)
        ẋ = Ji·x(t) + Jd·x(t − τ) (1/s). Jd may be singular (rank r < n).
    omega_max : float
        Sweep limit in rad/s, e.g. :func:`spine_ref.analysis.tdfmax.tdfmax`.
    n_grid : int
        Number of sweep frequencies (half geometric over 16 decades, half uniform; see
        :func:`frequency_grid`). The grid only brackets crossings; each is refined by brentq.
    method : "reduced" (batched r×r standard eigenproblem) or "generalized" (scipy.linalg.eig
        on the pencil, homogeneous output, infinite λ dropped).
    rank_rtol : relative singular-value threshold for rank Jd (default n·eps).
    near_tol : cells where some |μ|_(k) − 1 is within ``near_tol`` at an end point without a
        sign change are re-swept with ``n_sub`` sub-points (two crossings in one cell, grazing),
        if also the slope test below says two crossings could hide there.
    near_slope_factor : S. A cell [a, b] of width h with g_a, g_b of one sign can hold two
        crossings only if g turns round inside it, which needs |g_a| + |g_b| ≤ max|g′|·h
        (g ≥ g_a − max|g′|(ω − a) and g ≥ g_b − max|g′|(b − ω)). max|g′| is estimated by S times
        the largest secant slope |Δg|/h of the cell and its two neighbours; cells failing the
        test are not re-swept (a flat |μ| − 1 of −0.03 over 10 decades, as the trunk has, would
        otherwise re-sweep every cell). ``None`` re-sweeps every near cell (the plain rule).
        Cells next to a point whose eigenvalues were skipped (norm bound, below) always count.
    certify : the sweep's eigenvalues are replaced by Gershgorin-certified bounds where a
        certificate holds (:func:`certified_moduli`: the sign of every |μ|_(k) − 1 is exact, so
        the coarse brackets are the same; a bounded value stands for the modulus where the
        eigenvalue is not computed, as with the norm-bound skip). False: ``eigvals`` at every
        swept point (the port as verified before; tests compare the two). Used by
        ``method="reduced"`` only; the generalized method keeps its own eigenproblem.
    prescreen : with ``certify``, two cheaper certificates take the points they can before the
        certified sweep (:meth:`_Sweep.moduli_sweep`): the modal norm bound β(ω) skips points
        without forming K, and the low-band certificate (:class:`_LowBand`) gives the exact
        signs over the low decades where one modulus lies a hair off 1. Same grid, same exact
        signs at every grid point (so the same coarse brackets), same brentq refinement on the
        exact K: the same crossings (tests/test_delay_margin.py compare with ``prescreen=False``
        and with ``certify=False``). False: the certified sweep of issue 10 alone.
    zero_tol : Ji + Jd counts as singular (a root at s = 0 for every τ, the ω → 0 limit λ = 1)
        if σ_min(Ji + Jd) ≤ zero_tol·max(1, ‖Ji + Jd‖₂); default 100·n·eps. Such a case is
        returned as a Crossing with omega = 0, tau = 0.

    Returns
    -------
    list[Crossing]
        Sorted by ``tau``; empty when no root ever reaches the imaginary axis (delay-independent
        behaviour, given stability at τ = 0).
    """
    Ji, Jd = validate_pair(Ji, Jd)
    n = Ji.shape[0]
    if method not in ("reduced", "generalized"):
        raise ValueError(f"method must be 'reduced' or 'generalized', got {method!r}")
    rank_rtol = _default_rank_rtol(n) if rank_rtol is None else rank_rtol
    zero_tol = 100 * n * np.finfo(float).eps if zero_tol is None else zero_tol
    certify = certify and method == "reduced"   # "generalized" stays the literal cross-check
    crossings: list[Crossing] = []

    # ω → 0: λ = 1 at ω = 0 ⇔ det(Ji + Jd) = 0: s = 0 is a root for every delay.
    zero = _zero_frequency_root(Ji + Jd, zero_tol)
    if zero is not None:
        crossings.append(zero)

    sweep = _Sweep(Ji, Jd, method, rank_rtol, prescreen=prescreen and certify)
    grid = frequency_grid(float(omega_max), int(n_grid))
    if sweep.r == 0 or grid.size < 2:
        return sorted(crossings, key=lambda c: c.tau)
    # points where the norm bound b(ω) ≥ max|μ| is below 1 − near_tol cannot be near a crossing:
    # their eigenvalues are skipped and |μ|_(k) is replaced by b(ω) (sign of g exact, |g| ≥ near_tol)
    g, skipped = sweep.moduli_sweep(grid, skip_below=1.0 - near_tol, certify=certify)
    g = g - 1.0                                                          # (m, r)

    brackets: set[tuple[int, float, float]] = set()
    # |μ| − 1 within round-off of 0 carries no sign: at ω → 0 on a tangency (e.g. ẋ = −x − x(t−τ),
    # |μ| = 1/sqrt(1 + ω²)) the computed value flips sign at random below ~n·eps. A sign change
    # counts only between values beyond this noise level (64·n·eps ≈ 5e-13 for n = 36).
    noise = 64 * n * np.finfo(float).eps
    brackets |= _sign_change_brackets(grid, g, noise)
    # near misses: re-sweep the cell finer (once)
    near = _near_cells(grid, g, skipped, near_tol, near_slope_factor)
    if near.size:
        sub = np.concatenate([np.linspace(grid[i], grid[i + 1], n_sub + 1)[1:-1] for i in near])
        gs = sweep.moduli_sweep(sub, certify=certify) - 1.0
        # sub-cells: each near cell with its end points
        for j, i in enumerate(near):
            w = np.concatenate([[grid[i]], sub[j * (n_sub - 1):(j + 1) * (n_sub - 1)],
                                [grid[i + 1]]])
            gg = np.vstack([g[i], gs[j * (n_sub - 1):(j + 1) * (n_sub - 1)], g[i + 1]])
            brackets |= _sign_change_brackets(w, gg, noise)

    for k, a, b in sorted(brackets):
        c = _refine_crossing(sweep, Ji, Jd, k, a, b)
        if c is not None:
            crossings.append(c)
    return _deduplicated(crossings)


def _zero_frequency_root(J0: np.ndarray, zero_tol: float) -> Crossing | None:
    """The crossing at ω = 0, τ = 0 when Ji + Jd is singular (s = 0 a root for every delay)."""
    sv = np.linalg.svd(J0, compute_uv=False)
    if sv[-1] <= zero_tol * max(1.0, sv[0]):
        return Crossing(0.0, 0.0, 0.0, math.inf, 1.0 + 0j, float(sv[-1]), 0,
                        complex(np.nan, np.nan))
    return None


def _sign_change_brackets(w: np.ndarray, gg: np.ndarray, noise: float) -> set:
    """{(k, ω_a, ω_b)}: consecutive points of ``w`` between which |μ|_(k) − 1 (``gg``, (m, r))
    changes sign, counting only values beyond ``noise``; a bracket spans any round-off-level
    points between."""
    out = set()
    s = np.where(np.abs(gg) > noise, np.sign(gg), 0.0)
    for k in np.flatnonzero(np.any(s > 0, axis=0) & np.any(s < 0, axis=0)):
        nz = np.flatnonzero(s[:, k])            # points whose sign is meaningful
        flips = np.flatnonzero(s[nz[:-1], k] * s[nz[1:], k] < 0)
        for j in flips:
            out.add((int(k), float(w[nz[j]]), float(w[nz[j + 1]])))
    return out


def _near_cells(grid, g, skipped, near_tol: float, near_slope_factor) -> np.ndarray:
    """Indices of the cells to re-sweep: no sign change, some |μ| − 1 within ``near_tol`` at an
    end, and (with a slope factor) room for g to turn round inside (tdfind's docstring)."""
    near_cell = ((np.minimum(np.abs(g[:-1]), np.abs(g[1:])) < near_tol)
                 & (np.sign(g[:-1]) == np.sign(g[1:])))                  # (m−1, r)
    if near_slope_factor is not None and np.any(near_cell):
        h = np.diff(grid)[:, None]
        slope = np.abs(np.diff(g, axis=0)) / h                           # secant slopes
        pad = np.vstack([slope[:1], slope, slope[-1:]])
        smax = np.maximum(np.maximum(pad[:-2], pad[1:-1]), pad[2:])      # cell and neighbours
        turn = np.abs(g[:-1]) + np.abs(g[1:]) <= near_slope_factor * smax * h
        sk = np.concatenate([[False], skipped, [False]])
        touch = sk[:-3] | sk[1:-2] | sk[2:-1] | sk[3:]                   # i−1 … i+2 skipped
        near_cell &= turn | touch[:, None]
    return np.nonzero(np.any(near_cell, axis=1))[0]


def _refine_crossing(sweep, Ji, Jd, k: int, a: float, b: float) -> Crossing | None:
    """The crossing of mode ``k`` bracketed by [a, b], refined by brentq on the exact moduli;
    None if the exact moduli do not change sign there (even after widening by one cell)."""
    f = lambda w, k=k: float(sweep.moduli([w])[0, k] - 1.0)  # noqa: E731
    fa, fb = f(a), f(b)
    if fa * fb > 0:
        # the modal sweep and the exact K disagree in sign at an end point (|g| ≲ 1e-10):
        # widen the bracket by one cell width on each side
        d = b - a
        a2, b2 = max(a - d, 0.5 * a), b + d
        fa2, fb2 = f(a2), f(b2)
        if fa2 * fb < 0:
            a, fa = a2, fa2
        elif fa * fb2 < 0:
            b, fb = b2, fb2
    if fa == 0:
        w_star = a
    elif fb == 0:
        w_star = b
    elif fa * fb > 0:
        return None
    else:
        w_star = brentq(f, a, b, xtol=1e-15 * max(b, 1.0), rtol=4 * np.finfo(float).eps,
                        maxiter=200)
    mu = sweep.mu([w_star])[0]
    j = int(np.argmin(np.abs(np.abs(mu) - 1.0)))
    lam = 1.0 / mu[j]
    theta = float(np.mod(-np.angle(lam), TWO_PI))
    if theta >= TWO_PI:  # mod can round up to 2π
        theta = 0.0
    tau = theta / w_star
    dsdtau = _crossing_direction(Ji, Jd, w_star, tau)
    if np.isfinite(dsdtau.real) and abs(dsdtau.real) > 1e-12 * max(abs(dsdtau), 1e-300):
        direction = int(np.sign(dsdtau.real))
    else:
        direction = 0
    return Crossing(float(w_star), theta, float(tau), TWO_PI / w_star,
                    complex(lam), float(abs(abs(lam) - 1.0)), direction, dsdtau)


def _deduplicated(crossings: list[Crossing]) -> list[Crossing]:
    """The same physical crossing can be bracketed twice (sub-sweep + coarse): one of each,
    sorted by τ."""
    crossings = sorted(crossings, key=lambda c: (c.omega, c.tau))
    unique: list[Crossing] = []
    for c in crossings:
        if unique and abs(c.omega - unique[-1].omega) <= 1e-9 * max(c.omega, 1e-300) \
                and abs(c.theta - unique[-1].theta) <= 1e-7:
            continue
        unique.append(c)
    return sorted(unique, key=lambda c: c.tau)
