"""Exact solutions of linear constant-delay DDEs with constant history (method of steps), as
references for ``spine_ref.analysis.dde.solve_dde``. Nothing here calls the solver under test.

1. :func:`unit_delay_decay` — ẋ = −x(t − 1), x ≡ 1 on [−1, 0]. On [m − 1, m] (m = 1, 2, …)

       x(t) = Σ_{k=0}^{m} (−1)^k (t − k + 1)^k / k!                      (piecewise polynomial)

   (induction: the k-th term integrates the (k−1)-th shifted by one).
2. :func:`scalar_pieces` / :func:`scalar_exact` — ẋ = a·x + b·x(t − τ), x ≡ c for t ≤ 0, by the
   method of steps in exact rational arithmetic (sympy ``Poly`` over ℚ), evaluated with 30-digit
   mpmath arithmetic. On interval k, t = kτ + u with u ∈ [0, τ], the piece is

       a ≠ 0:  x_k = e^{a u}·P_k(u) + q_k,    a = 0:  x_k = P_k(u),

   with P_k a polynomial in u whose coefficients are polynomials in E = e^{aτ} with rational
   coefficients. Substituting into ẋ_k(u) = a x_k(u) + b x_{k−1}(u) (the delayed argument
   t − τ = (k − 1)τ + u is the SAME local u on the previous interval) and matching the e^{au}
   and constant parts gives the exact recurrence

       P_k′ = b·P_{k−1},   q_k = −(b/a)·q_{k−1}          (a = 0: P_k′ = b·P_{k−1}),
       P_k(0) = E·P_{k−1}(τ) + q_{k−1} − q_k              (continuity x_k(0) = x_{k−1}(τ)),

   started from the history P_{−1} = 0, q_{−1} = c (a = 0: P_{−1} = c, E = 1). Only
   polynomial integration of rationals is involved (no symbolic ``integrate``); the pieces are
   checked in tests/test_dde.py to satisfy the DDE and continuity symbolically, and to agree
   with the block-expm form (3) and with (1).
3. :func:`linear_exact` — ẋ = A·x + B·x(t − τ) (n × n), x ≡ h for t < 0, x(0) = y0: the method of
   steps as ONE linear ODE. With x_j(s) = x(jτ + s), s ∈ [0, τ], the stack
   w = [x_K; x_{K−1}; …; x_0; h] obeys ẇ = M·w with M block lower-bidiagonal
   (ẋ_j = A x_j + B x_{j−1}, ẋ_0 = A x_0 + B h, ḣ = 0) and w(0) = [x_{K−1}(τ); …; x_0(τ); y0; h],
   so x at any t is a block of expm(M·s)·w(0): the action of the exponential on w(0)
   (scipy.sparse.linalg.expm_multiply, Al-Mohy & Higham 2011, truncated Taylor series with
   scaling to the unit round-off 2⁻⁵³; error ~ eps·‖M‖τ like a full scipy.linalg.expm, which
   agrees to 8e−16 of max|x| = 2.17 on 16.1's 36-state system at 1/10 of its cost).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.sparse.linalg import expm_multiply

# sympy (≈ 1–2 s to import) is imported inside the two exact-arithmetic functions that use it: every
# `spine-ref verify`/`oracle` process imports this module (through the report's oracle inputs),
# and most of them never call those two.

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
    """Exact pieces of ẋ = a x + b x(t − τ), x ≡ c (t ≤ 0), on the intervals k = 0 …
    n_intervals − 1 (module docstring (2)). Parameters are strings of exact rationals (e.g.
    "-1/2") so the algebra is exact. Returns (u, E, pieces) with pieces a tuple of (P_k, q_k):
    P_k a sympy ``Poly`` in (u, E) over ℚ, q_k a sympy Rational; x(kτ + u) = e^{au}·P_k(u, E)
    + q_k with E = e^{aτ} (for a = 0: E = 1 and q_k = 0)."""
    import sympy as sp

    a, b, tau, c = (sp.Rational(v) for v in (a, b, tau, c))
    u, E = sp.symbols("u E")
    if a == 0:
        P_prev, q_prev, E_val = sp.Poly(c, u, E, domain="QQ"), sp.Integer(0), 1
    else:
        P_prev, q_prev, E_val = sp.Poly(0, u, E, domain="QQ"), c, E
    pieces = []
    for _ in range(n_intervals):
        q = -b / a * q_prev if a != 0 else sp.Integer(0)
        P = (b * P_prev).integrate(u)                     # P_k′ = b P_{k−1}, P(0) = 0
        start = E_val * P_prev.as_expr().subs(u, tau) + q_prev - q   # x_{k−1}(τ) − q_k
        P = P + sp.Poly(start, u, E, domain="QQ")
        pieces.append((P, q))
        P_prev, q_prev = P, q
    return u, E, tuple(pieces)


def scalar_exact(a, b, tau, c, t, digits: int = 30) -> np.ndarray:
    """Evaluate the exact solution of ẋ = a x + b x(t − τ), x ≡ c (t ≤ 0) at times t ≥ 0.
    a, b, tau, c: numbers or strings convertible to exact rationals (floats are converted with
    their decimal repr, e.g. 0.1 → 1/10). Each t is converted to an mpmath number exactly
    (binary float), u = t − kτ and the piece are evaluated with ``digits`` significant digits."""
    import mpmath
    import sympy as sp

    t = np.atleast_1d(np.asarray(t, dtype=float))
    a_q, b_q, tau_q, c_q = (sp.Rational(str(v)) for v in (a, b, tau, c))
    n_int = int(math.floor(float(t.max()) / float(tau_q))) + 1 if t.size else 1
    _, _, pieces = scalar_pieces(str(a_q), str(b_q), str(tau_q), str(c_q), n_int)
    out = np.empty(t.size)
    with mpmath.workdps(digits):
        am = mpmath.mpf(a_q.p) / a_q.q
        taum = mpmath.mpf(tau_q.p) / tau_q.q
        Em = mpmath.exp(am * taum)
        # coefficient of u^i: Σ_j r_ij E^j, evaluated once per piece
        coefs = []
        for P, q in pieces:
            deg = P.degree(P.gens[0])
            cu = [mpmath.mpf(0)] * (deg + 1)
            for (i, j), r in P.terms():
                cu[i] += mpmath.mpf(r.p) / r.q * Em ** j
            coefs.append((cu, mpmath.mpf(q.p) / q.q))
        for i, ti in enumerate(t):
            if ti <= 0:
                out[i] = float(c_q)
                continue
            k = min(int(math.floor(ti / float(tau_q))), len(pieces) - 1)
            um = mpmath.mpf(float(ti)) - k * taum
            cu, q = coefs[k]
            out[i] = float(mpmath.exp(am * um) * mpmath.polyval(cu[::-1], um) + q)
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
        wk_end = expm_multiply(M_of(k - 1) * tau, w0[k - 1])     # [x_{k−1}(τ) … x_0(τ), h]
        w0.append(np.concatenate([wk_end[:-n], x0, h]))
    for i, ti in enumerate(t):
        if ti < 0:
            out[:, i] = h
            continue
        k = min(int(math.floor(ti / tau)), K)
        s = ti - k * tau
        out[:, i] = expm_multiply(M_of(k) * s, w0[k])[:n]
    return out


def trunk_like_delay_system(seed: int = 1, n2: int = 18, r: int = 8):
    """A seeded 2·n2 × 2·n2 test system shaped like the trunk's linearisation (docs/model.md §8):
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
