"""Independent reference for the delay margin: rightmost characteristic roots of
ẋ = Ji·x(t) + Jd·x(t − τ) by Chebyshev pseudospectral discretisation of the infinitesimal
generator of the solution semigroup (Breda, Maset & Vermiglio, SIAM J. Sci. Comput. 27 (2005)
482–495; the method behind DDE-BIFTOOL's/TRACE-DDE's eigenvalue solvers).

The state of the DDE is the history segment φ on [−τ, 0]. Its generator is A·φ = φ′ on the
domain {φ : φ′(0) = Ji·φ(0) + Jd·φ(−τ)}. Collocating φ at the N+1 Chebyshev extremal points
θ_i = τ(cos(iπ/N) − 1)/2 (θ_0 = 0, θ_N = −τ) gives the n(N+1) square matrix

    row block 0     : [Ji, 0, …, 0, Jd]                 (the domain condition at θ = 0)
    row blocks 1..N : (2/τ)·D[i, :] ⊗ I_n               (spectral derivative, D = cheb(N))

whose eigenvalues converge spectrally (exponentially in N) to the rightmost characteristic
roots. Nothing here uses Chen's frequency sweep (spine_ref.tdfind), so agreement is
independent evidence. Optionally each root is polished by Newton's method on the exact
nonlinear eigenproblem Δ(s)·u = (sI − Ji − Jd e^{−sτ})·u = 0.
"""
from __future__ import annotations

import numpy as np

__all__ = ["cheb", "generator_matrix", "rightmost_roots", "spectral_abscissa", "newton_root"]


def cheb(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev differentiation matrix D (N+1, N+1) and points x_j = cos(jπ/N) (Trefethen,
    Spectral Methods in MATLAB, 2000, program cheb.m)."""
    if N == 0:
        return np.zeros((1, 1)), np.ones(1)
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.hstack([2.0, np.ones(N - 1), 2.0]) * (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    dX = X - X.T
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D = D - np.diag(D.sum(axis=1))
    return D, x


def generator_matrix(Ji, Jd, tau: float, N: int) -> np.ndarray:
    """The n(N+1) × n(N+1) pseudospectral generator matrix described in the module docstring."""
    Ji = np.asarray(Ji, float)
    Jd = np.asarray(Jd, float)
    n = Ji.shape[0]
    D, _ = cheb(N)
    D = (2.0 / tau) * D                      # d/dθ on [−τ, 0], θ = τ(x − 1)/2
    A = np.kron(D, np.eye(n))
    A[:n, :] = 0.0
    A[:n, :n] = Ji
    A[:n, N * n:] += Jd
    return A


def newton_root(Ji, Jd, tau: float, s0: complex, maxit: int = 30, tol: float = 1e-13):
    """Polish a characteristic root: Newton on [Δ(s)u; cᴴu − 1] = 0 (u ∈ ℂⁿ, s ∈ ℂ).
    Returns (s, converged)."""
    Ji = np.asarray(Ji, float)
    Jd = np.asarray(Jd, float)
    n = Ji.shape[0]
    I = np.eye(n)
    s = complex(s0)
    Delta = s * I - Ji - Jd * np.exp(-s * tau)
    _, _, Vh = np.linalg.svd(Delta)
    u = Vh[-1].conj()
    c = u.copy()
    for _ in range(maxit):
        E = Jd * np.exp(-s * tau)
        Delta = s * I - Ji - E
        dDelta = I + tau * E
        F = np.concatenate([Delta @ u, [c.conj() @ u - 1.0]])
        Jac = np.zeros((n + 1, n + 1), complex)
        Jac[:n, :n] = Delta
        Jac[:n, n] = dDelta @ u
        Jac[n, :n] = c.conj()
        try:
            step = np.linalg.solve(Jac, -F)
        except np.linalg.LinAlgError:
            return s, False
        u = u + step[:n]
        s = s + step[n]
        if abs(step[n]) <= tol * max(1.0, abs(s)):
            return s, True
    return s, False


def rightmost_roots(Ji, Jd, tau: float, N: int = 40, k: int | None = 10,
                    refine: bool = False) -> np.ndarray:
    """Characteristic roots of ẋ = Ji x(t) + Jd x(t − τ), sorted by decreasing real part
    (1/s). ``k`` = how many to return (None = all n(N+1) approximations, of which only the
    rightmost part is accurate). ``refine`` polishes each returned root by Newton's method on
    the exact characteristic equation (a root that fails to converge is kept unpolished).
    τ = 0 returns eig(Ji + Jd)."""
    Ji = np.asarray(Ji, float)
    Jd = np.asarray(Jd, float)
    if tau == 0:
        ev = np.linalg.eigvals(Ji + Jd)
    else:
        ev = np.linalg.eigvals(generator_matrix(Ji, Jd, tau, N))
    ev = ev[np.argsort(-ev.real)]
    if k is not None:
        ev = ev[:k]
    if refine and tau != 0:
        out = []
        for s0 in ev:
            s, ok = newton_root(Ji, Jd, tau, s0)
            out.append(s if ok and abs(s - s0) < 1e-2 * max(1.0, abs(s0)) else s0)
        ev = np.array(out)
        ev = ev[np.argsort(-ev.real)]
    return ev


def spectral_abscissa(Ji, Jd, tau: float, N: int = 40, refine: bool = True) -> float:
    """max Re s over the characteristic roots (1/s), from :func:`rightmost_roots`."""
    return float(rightmost_roots(Ji, Jd, tau, N=N, k=6, refine=refine)[0].real)
