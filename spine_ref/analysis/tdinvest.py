"""Delay margin of ẋ = Ji·x(t) + Jd·x(t − τ) (Chen's method).

Ports ``tdinvest.m`` (docs/model.md §9), which calls ``tdfmax.m`` (frequency bound) and ``tdfind.m``
(crossings). The delay margin τm is the smallest delay at which a characteristic root reaches
the imaginary axis; for 0 ≤ τ < τm the system is asymptotically stable, provided it is at τ = 0
(Ji + Jd Hurwitz). docs/model.md §9: if τm < 0.06 s the posture counts as unstable (reflexes cannot act
faster than 60 ms); the nonlinear check simulates at 0.99·τm (docs/model.md §10).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from spine_ref.analysis.tdfind import Crossing, tdfind
from spine_ref.analysis.tdfmax import tdfmax, validate_pair

__all__ = ["DelayMarginResult", "tdinvest", "TAU_MIN_REFLEX",
           "STATUS_DELAY_INDEPENDENT", "STATUS_MARGIN", "STATUS_UNSTABLE_0"]

#: s — docs/model.md §9: reflexes cannot act faster than 60 ms.
TAU_MIN_REFLEX = 0.06

STATUS_DELAY_INDEPENDENT = "delay-independent stable"
STATUS_MARGIN = "margin found"
STATUS_UNSTABLE_0 = "unstable at zero delay"


@dataclass(frozen=True)
class DelayMarginResult:
    """Outcome of :func:`tdinvest`.

    tau_m : s — delay margin; ``inf`` if delay-independent stable, 0.0 if unstable at τ = 0.
    omega_c : rad/s — crossing frequency at τm (nan unless status is "margin found").
    crossings : all crossings found with 0 < ω ≤ omega_max, sorted by τ (see :class:`Crossing`).
    status : "delay-independent stable" | "margin found" | "unstable at zero delay".
    below_reflex_limit : τm < tau_min_reflex (posture counts as unstable, docs/model.md §9).
    message : human-readable summary.
    alpha0 : max Re eig(Ji + Jd), the spectral abscissa at τ = 0 (1/s).
    omega_max : the sweep limit used (rad/s, from tdfmax).
    tau_min_reflex : the reflex limit used (s).
    """

    tau_m: float
    omega_c: float
    crossings: tuple[Crossing, ...]
    status: str
    below_reflex_limit: bool
    message: str
    alpha0: float = math.nan
    omega_max: float = math.nan
    tau_min_reflex: float = TAU_MIN_REFLEX
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def stable_at_zero_delay(self) -> bool:
        return self.status != STATUS_UNSTABLE_0

    def simulation_delays(self, factors=(0.5, 0.75, 0.99, 1.0, 1.25)) -> np.ndarray:
        """Delays at which the thesis ran the nonlinear check (docs/model.md §10), s."""
        return np.asarray(factors, dtype=float) * self.tau_m


def tdinvest(Ji, Jd, tau_min_reflex: float = TAU_MIN_REFLEX, *, n_grid: int = 4000,
             method: str = "reduced", hurwitz_margin: float = 0.0,
             certify: bool = True, prescreen: bool = True) -> DelayMarginResult:
    """Delay margin of ``ẋ = Ji·x(t) + Jd·x(t − τ)`` — port of ``tdinvest.m`` (docs/model.md §9).

    Parameters
    ----------
    Ji, Jd : array_like, shape (n, n)
        Instantaneous and delayed (reflex) state matrices at the equilibrium, 1/s (n = 36 for the
        trunk: x = [θ; θ̇]).
    tau_min_reflex : float
        s; τm below it sets ``below_reflex_limit`` (docs/model.md §9: 0.06 s).
    n_grid, method, certify : passed to :func:`spine_ref.analysis.tdfind.tdfind` (certify: the
        Gershgorin-certified sweep, default; False computes eigenvalues at every swept point).
    prescreen : passed to :func:`spine_ref.analysis.tdfind.tdfind` (with certify: the modal norm
        bound and the low-band certificate before the certified sweep; False: without them).
    hurwitz_margin : τ = 0 counts as stable iff max Re eig(Ji + Jd) < −hurwitz_margin (1/s).

    Returns
    -------
    DelayMarginResult
        Never raises for the three outcomes; raises SpineRefInputError for bad input (naming
        ``Ji`` or ``Jd``).
    """
    Ji, Jd = validate_pair(Ji, Jd)
    alpha0 = float(np.max(np.linalg.eigvals(Ji + Jd).real))
    if not alpha0 < -hurwitz_margin:
        return DelayMarginResult(
            0.0, math.nan, (), STATUS_UNSTABLE_0, True,
            f"Ji + Jd is not Hurwitz (max Re eig = {alpha0:.6g} 1/s): unstable at zero delay, "
            f"delay margin 0", alpha0, math.nan, tau_min_reflex)
    wmax = tdfmax(Ji, Jd)
    # 1 % above the bound so a crossing exactly at the bound is bracketed
    crossings = tuple(c for c in tdfind(Ji, Jd, 1.01 * wmax, n_grid=n_grid, method=method,
                                             certify=certify, prescreen=prescreen)
                      if c.omega > 0)
    if not crossings:
        return DelayMarginResult(
            math.inf, math.nan, (), STATUS_DELAY_INDEPENDENT, False,
            f"no characteristic root reaches the imaginary axis for 0 < ω ≤ {1.01 * wmax:.6g} "
            f"rad/s: stable for every delay (τ = 0 spectral abscissa {alpha0:.6g} 1/s)",
            alpha0, wmax, tau_min_reflex)
    first = min(crossings, key=lambda c: c.tau)
    below = bool(first.tau < tau_min_reflex)
    msg = (f"delay margin τm = {first.tau:.6g} s at ω = {first.omega:.6g} rad/s "
           f"({len(crossings)} crossing frequenc{'y' if len(crossings) == 1 else 'ies'})")
    if below:
        msg += f"; τm < {tau_min_reflex} s: posture counts as unstable (docs/model.md §9)"
    if first.direction < 0:
        msg += "; warning: first crossing computed as stabilising, check the input"
    return DelayMarginResult(first.tau, first.omega, crossings, STATUS_MARGIN, below, msg,
                             alpha0, wmax, tau_min_reflex)
