"""Linear delay equations whose delay margins are known in closed form (derivations in
docs/delay_analysis.md). The one source of these cases for task 15.1 and tests/test_delay_margin.py.
"""
from __future__ import annotations

import math

import numpy as np


def scalar_margin(a: float, b: float) -> tuple[float, float]:
    """ẋ = a x + b x(t − τ): ω = sqrt(b² − a²), τm = arccos(−a/b)/ω (|b| > |a|, a + b < 0).
    Returns (τm, ω)."""
    w = math.sqrt(b * b - a * a)
    return math.acos(-a / b) / w, w


def second_order(c: float, k: float, g: float):
    """ẍ + c ẋ + k x = −g x(t − τ) as 2×2 first order; Jd = [[0, 0], [−g, 0]] (rank 1)."""
    Ji = np.array([[0.0, 1.0], [-k, -c]])
    Jd = np.array([[0.0, 0.0], [-g, 0.0]])
    return Ji, Jd


def second_order_crossings(c: float, k: float, g: float) -> list[tuple[float, float]]:
    """(ω, τ) with ω from (k − ω²)² + c²ω² = g² and τ = (π − atan2(cω, k − ω²))/ω, sorted."""
    # quadratic in W = ω²: W² + (c² − 2k) W + (k² − g²) = 0
    p, q = c * c - 2 * k, k * k - g * g
    disc = p * p - 4 * q
    out = []
    if disc < 0:
        return out
    for W in ((-p + math.sqrt(disc)) / 2, (-p - math.sqrt(disc)) / 2):
        if W > 0:
            w = math.sqrt(W)
            out.append((w, (math.pi - math.atan2(c * w, k - W)) / w))
    return sorted(out)


def block_diagonal(blocks):
    """(Ji, Jd) of decoupled blocks [(Ji_1, Jd_1), …]: its margin is the smallest of the blocks'."""
    n = sum(A.shape[0] for A, _ in blocks)
    Ji, Jd = np.zeros((n, n)), np.zeros((n, n))
    i = 0
    for A, B in blocks:
        m = A.shape[0]
        Ji[i:i + m, i:i + m], Jd[i:i + m, i:i + m] = A, B
        i += m
    return Ji, Jd


#: scalar (−1, −2) [margin 1.2092 s], second order (0.5, 1, 2) [0.2580 s], scalar (−3, −1)
#: [delay-independent]
BLOCKS = [(np.array([[-1.0]]), np.array([[-2.0]])), second_order(0.5, 1.0, 2.0),
          (np.array([[-3.0]]), np.array([[-1.0]]))]
