"""Exact solutions of linear constant-delay DDEs with constant history (method of steps), as
references for ``spine_ref.dde.solve_dde``. Nothing here calls the solver under test.

1. :func:`unit_delay_decay` — ẋ = −x(t − 1), x ≡ 1 on [−1, 0]. On [m − 1, m] (m = 1, 2, …)

       x(t) = Σ_{k=0}^{m} (−1)^k (t − k + 1)^k / k!                      (piecewise polynomial)

   (induction: the k-th term integrates the (k−1)-th shifted by one).
2. :func:`scalar_pieces` / :func:`scalar_exact` — ẋ = a·x + b·x(t − τ), x ≡ c for t ≤ 0, by the
   method of steps done symbolically in sympy with exact rational arithmetic:
   x_k(t) = e^{a(t − kτ)}·x_{k−1}(kτ) + ∫_{kτ}^{t} e^{a(t − s)}·b·x_{k−1}(s − τ) ds on
   [kτ, (k+1)τ], evaluated with 30-digit mpmath arithmetic.
3. :func:`linear_exact` — ẋ = A·x + B·x(t − τ) (n × n), x ≡ h for t < 0, x(0) = y0: the method of
   steps as ONE linear ODE. With x_j(s) = x(jτ + s), s ∈ [0, τ], the stack
   w = [x_K; x_{K−1}; …; x_0; h] obeys ẇ = M·w with M block lower-bidiagonal
   (ẋ_j = A x_j + B x_{j−1}, ẋ_0 = A x_0 + B h, ḣ = 0) and w(0) = [x_{K−1}(τ); …; x_0(τ); y0; h],
   so x at any t is a block of expm(M·s)·w(0) (scipy.linalg.expm; error ~ eps·‖M‖τ).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import scipy.linalg
import sympy as sp

__all__ = ["unit_delay_decay", "scalar_pieces", "scalar_exact", "linear_exact",
           "trunk_like_delay_system"]


def unit_delay_decay(t) -> np.ndarray:
    """x(t) of ẋ = −x(t − 1), x ≡ 1 for t ≤ 0 (t ≥ 0 array or scalar)."""
    t = np.asarray(t, dtype=float)
    out = np.empty_like(t)
    flat_t, flat_o = t.ravel(), out.ravel()
    for i, ti in enumerate(flat_t):
        if ti <= 0:
            flat_o[i] = 1.0
            continue
        m = int(math.ceil(ti))
        flat_o[i] = sum((-1) ** k * (ti - k + 1) ** k / math.factorial(k) for k in range(m + 1))
    return out


@lru_cache(maxsize=32)
def scalar_pieces(a: str, b: str, tau: str, c: str, n_intervals: int) -> tuple:
    """Symbolic pieces x_k(t), k = 0 … n_intervals − 1, of ẋ = a x + b x(t − τ), x ≡ c (t ≤ 0).
    Parameters are strings of exact rationals (e.g. "-1/2") so the algebra is exact.
    Returns (t_symbol, tuple of sympy expressions)."""
    a, b, tau, c = (sp.Rational(v) for v in (a, b, tau, c))
    t, s = sp.symbols("t s", real=True)
    prev = c                       # history as a function of t (constant)
    x_start = c                    # x at the start of the interval
    pieces = []
    for k in range(n_intervals):
        tk = k * tau
        integrand = sp.exp(a * (t - s)) * b * sp.sympify(prev).subs(t, s - tau)
        xk = sp.exp(a * (t - tk)) * x_start + sp.integrate(integrand, (s, tk, t))
        xk = sp.expand(xk)
        pieces.append(xk)
        x_start = xk.subs(t, tk + tau)
        prev = xk
    return t, tuple(pieces)


def scalar_exact(a, b, tau, c, t, digits: int = 30) -> np.ndarray:
    """Evaluate the exact solution of ẋ = a x + b x(t − τ), x ≡ c (t ≤ 0) at times t ≥ 0.
    a, b, tau, c: numbers or strings convertible to exact rationals (floats are converted with
    their decimal repr, e.g. 0.1 → 1/10)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    tau_q = sp.Rational(str(tau))
    n_int = int(math.floor(float(t.max()) / float(tau_q))) + 1 if t.size else 1
    tsym, pieces = scalar_pieces(str(sp.Rational(str(a))), str(sp.Rational(str(b))),
                                 str(tau_q), str(sp.Rational(str(c))), n_int)
    fns = [sp.lambdify(tsym, p, modules="mpmath") for p in pieces]
    import mpmath

    out = np.empty(t.size)
    with mpmath.workdps(digits):
        for i, ti in enumerate(t):
            if ti <= 0:
                out[i] = float(sp.Rational(str(c)))
                continue
            k = min(int(math.floor(ti / float(tau_q))), len(fns) - 1)
            out[i] = float(fns[k](mpmath.mpf(ti)))
    return out


def linear_exact(A, B, tau: float, t, history, y0=None) -> np.ndarray:
    """Exact x(t) of ẋ = A x(t) + B x(t − τ), x ≡ history (n,) for t < 0, x(0) = y0 (default
    history), at times t ≥ 0 (shape (m,)). Returns shape (n, m). See module docstring (3)."""
    A = np.atleast_2d(np.asarray(A, float))
    B = np.atleast_2d(np.asarray(B, float))
    n = A.shape[0]
    h = np.asarray(history, float).reshape(n)
    x0 = h if y0 is None else np.asarray(y0, float).reshape(n)
    t = np.atleast_1d(np.asarray(t, float))
    K = int(math.floor(float(t.max()) / tau)) if t.size else 0
    out = np.empty((n, t.size))

    def M_of(k):  # blocks [x_k, …, x_0, h]
        m = k + 2
        M = np.zeros((n * m, n * m))
        for j in range(k + 1):
            r = j * n
            M[r:r + n, r:r + n] = A
            M[r:r + n, r + n:r + 2 * n] = B   # x_{k−j} driven by x_{k−j−1} (or by h)
        return M

    # w_k(0) for k = 0 … K
    w0 = [np.concatenate([x0, h])]
    for k in range(1, K + 1):
        wk_end = scipy.linalg.expm(M_of(k - 1) * tau) @ w0[k - 1]     # [x_{k−1}(τ) … x_0(τ), h]
        w0.append(np.concatenate([wk_end[:-n], x0, h]))
    for i, ti in enumerate(t):
        if ti < 0:
            out[:, i] = h
            continue
        k = min(int(math.floor(ti / tau)), K)
        s = ti - k * tau
        out[:, i] = (scipy.linalg.expm(M_of(k) * s) @ w0[k])[:n]
    return out


def trunk_like_delay_system(seed: int = 1, n2: int = 18, r: int = 8):
    """A seeded 2·n2 × 2·n2 test system shaped like the trunk's linearisation (SPEC §8):
    x = [θ; θ̇], ẋ = Ji x(t) + Jd x(t − τ) with

        Ji = [[0, I], [−(K − 2G), −0.5 I]],   Jd = [[0, 0], [−3G, −0.1G]],

    K = BBᵀ/n2 + 0.2 I (passive stiffness, B standard normal), G = PPᵀ/r of rank r (reflex
    stiffness/damping feed only the acceleration rows, so rank Jd = r). Ji alone is unstable (the
    −2G "gravity-like" negative stiffness), Ji + Jd is Hurwitz, so the delay margin is finite
    (for seed 1: τm ≈ 0.0793 s at ω ≈ 2.31 rad/s). Returns (Ji, Jd)."""
    rng = np.random.default_rng(seed)
    Bm = rng.standard_normal((n2, n2))
    K = Bm @ Bm.T / n2 + 0.2 * np.eye(n2)
    P = rng.standard_normal((n2, r))
    G = P @ P.T / r
    Z = np.zeros((n2, n2))
    Ji = np.block([[Z, np.eye(n2)], [-(K - 2 * G), -0.5 * np.eye(n2)]])
    Jd = np.block([[Z, Z], [-3 * G, -0.1 * G]])
    return Ji, Jd
