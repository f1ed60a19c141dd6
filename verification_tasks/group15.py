"""Group 15 — time-delay analysis (task 15.1; tdinvest.m, tdfind.m, tdfmax.m — SPEC §9).

Generic, model-independent part (this file, done):
  * closed-form delay margins — scalar ẋ = a x + b x(t − τ): ω = √(b² − a²), τm = arccos(−a/b)/ω;
    second order ẍ + cẋ + kx = −g x(t − τ): ω² from (k − ω²)² + c²ω² = g²,
    τ = (π − atan2(cω, k − ω²))/ω; a block-diagonal system (margin = min of the blocks);
    derivations in docs/delay_analysis.md;
  * an independent implementation — the spectral abscissa of the seeded rank-deficient 36×36
    trunk-like system by Chebyshev pseudospectral discretisation of the DDE's infinitesimal
    generator (Breda–Maset–Vermiglio), which must be < 0 at 0.99·τm and > 0 at 1.01·τm.

Model part (NOT done yet — see ``model_outputs_15_1`` / ``model_checks_15_1``): the margin of the
trunk model at the optimum (Ji, Jd from spineacc at the optimal activations) and the nonlinear
simulation at 0.5/0.75/0.99/1.25·τm. Until it is wired, the task carries a failing
"[pending] …" check, so it is never reported as passed on the generic part alone.
"""
from __future__ import annotations

import math

import numpy as np

from spine_ref.tdinvest import tdinvest
from verification_tasks.references.linear_dde_exact import trunk_like_delay_system
from verification_tasks.references.pseudospectral import rightmost_roots, spectral_abscissa

from .registry import check, check_bool, compare, task

SCALAR = [(-1.0, -2.0), (0.0, -1.0), (0.5, -1.0), (-3.0, -3.5), (2.0, -10.0)]
SECOND = [(0.5, 1.0, 2.0), (1.0, 4.0, 10.0), (0.2, 1.0, 0.5)]
# brentq-refined crossings: ≈ 1e2·eps relative in ω for these O(1) cases, ×50 for θ and τ = θ/ω
REL_TOL = 1e-12
REL_TOL_REASON = ("crossing refined by brentq to 4·eps in ω; |μ|−1 round-off of a few eps "
                  "amplified ≤ 1e2 by 1/(ω·d|μ|/dω) for these O(1) cases, ×50 for θ, τ = θ/ω")


def _second_order(c, k, g):
    return np.array([[0.0, 1.0], [-k, -c]]), np.array([[0.0, 0.0], [-g, 0.0]])


def _block_system():
    blocks = [(np.array([[-1.0]]), np.array([[-2.0]])), _second_order(0.5, 1.0, 2.0),
              (np.array([[-3.0]]), np.array([[-1.0]]))]
    n = 4
    Ji, Jd = np.zeros((n, n)), np.zeros((n, n))
    i = 0
    for A, B in blocks:
        m = A.shape[0]
        Ji[i:i + m, i:i + m], Jd[i:i + m, i:i + m] = A, B
        i += m
    return Ji, Jd


# ---- hook for the trunk model (to be added by whoever wires the model) -------------------------
def model_outputs_15_1(ctx) -> dict[str, np.ndarray] | None:
    """TODO(model): candidate arrays of the trunk-model part of 15.1 — e.g. ``tau_m`` and
    ``omega_c`` from ``tdinvest(Ji, Jd)`` with Ji, Jd at the optimum (ctx.memo the optimum), and
    the D(t) verdict slopes of the nonlinear simulations at 0.5/0.75/0.99/1.25·τm (SPEC §10).
    Return None while not wired."""
    return None


def model_checks_15_1(ctx, out: dict) -> list | None:
    """TODO(model): reference side of the trunk-model part — e.g. pseudospectral spectral
    abscissa of the model's (Ji, Jd) at 0.99/1.01·τm, and "simulation at 0.99·τm approaches
    equilibrium, at 1.25·τm diverges". Return None while not wired."""
    return None


# ---- the task ---------------------------------------------------------------------------------
@task("15.1", kind="independent implementation",
      reference="closed-form margins (scalar, second-order, block-diagonal) and the spectral "
                "abscissa of a Chebyshev pseudospectral discretisation of the DDE generator "
                "(Breda–Maset–Vermiglio) on a seeded rank-deficient 36×36 system")
def outputs_15_1(ctx) -> dict[str, np.ndarray]:
    out = {}
    out["scalar_tau_m"] = np.array([tdinvest([[a]], [[b]]).tau_m for a, b in SCALAR])
    out["scalar_omega_c"] = np.array([tdinvest([[a]], [[b]]).omega_c for a, b in SCALAR])
    out["scalar_delay_independent"] = np.array(
        [math.isinf(tdinvest([[a]], [[b]]).tau_m) for a, b in ((-1.0, -1.0), (-2.0, 1.0))],
        dtype=float)
    sec = [tdinvest(*_second_order(*p)) for p in SECOND]
    out["second_tau_m"] = np.array([r.tau_m for r in sec])
    out["block_tau_m"] = np.array([tdinvest(*_block_system()).tau_m])
    r36 = ctx.memo(("15.1", "tdinvest36"), lambda: tdinvest(*trunk_like_delay_system()))
    out["sys36_tau_m"] = np.array([r36.tau_m])
    out["sys36_omega_c"] = np.array([r36.omega_c])
    m = model_outputs_15_1(ctx)
    if m:
        out.update({"model_" + k: v for k, v in m.items()})
    return out


@outputs_15_1.checks
def checks_15_1(ctx, out) -> list:
    res = []
    # scalar closed form
    ref_w = np.array([math.sqrt(b * b - a * a) for a, b in SCALAR])
    ref_t = np.array([math.acos(-a / b) for a, b in SCALAR]) / ref_w
    res.append(compare("scalar τm vs arccos(−a/b)/√(b²−a²)", out["scalar_tau_m"], ref_t,
                       REL_TOL, REL_TOL_REASON, rel=True))
    res.append(compare("scalar ω vs √(b²−a²)", out["scalar_omega_c"], ref_w, REL_TOL,
                       REL_TOL_REASON, rel=True))
    res.append(check_bool("scalar |b| ≤ −a is delay-independent (τm = ∞)",
                          bool(np.all(out["scalar_delay_independent"] == 1.0))))
    # second-order closed form
    ref2 = []
    for c, k, g in SECOND:
        p, q = c * c - 2 * k, k * k - g * g
        Ws = [W for W in ((-p + math.sqrt(p * p - 4 * q)) / 2, (-p - math.sqrt(p * p - 4 * q)) / 2)
              if W > 0]
        ref2.append(min((math.pi - math.atan2(c * math.sqrt(W), k - W)) / math.sqrt(W)
                        for W in Ws))
    res.append(compare("second-order τm vs quartic modulus + phase", out["second_tau_m"],
                       np.array(ref2), REL_TOL, REL_TOL_REASON, rel=True))
    # block diagonal: min of the blocks' closed forms (scalar 1.2092 s, second order 0.2580 s)
    ref_block = min(math.acos(-0.5) / math.sqrt(3.0), ref2[0])
    res.append(compare("block-diagonal τm = min of blocks", out["block_tau_m"],
                       np.array([ref_block]), REL_TOL, REL_TOL_REASON, rel=True))
    # pseudospectral, 36×36
    Ji, Jd = trunk_like_delay_system()
    tm = float(out["sys36_tau_m"][0])
    a_lo = spectral_abscissa(Ji, Jd, 0.99 * tm, N=24)
    a_hi = spectral_abscissa(Ji, Jd, 1.01 * tm, N=24)
    res.append(check_bool("36×36: pseudospectral abscissa < 0 at 0.99·τm and > 0 at 1.01·τm",
                          a_lo < 0 < a_hi,
                          detail=f"α(0.99τm) = {a_lo:.3e}, α(1.01τm) = {a_hi:.3e} 1/s (N = 24)"))
    s = rightmost_roots(Ji, Jd, tm, N=24, k=4, refine=True)
    top = s[np.argmin(np.abs(s - 1j * float(out["sys36_omega_c"][0])))]
    res.append(check("36×36: |Re s| of the pseudospectral root at τm", abs(top.real), 1e-9,
                     "Newton-polished root; Re s ≈ (dRe s/dτ ≈ 5 1/s²)·δτ with δτ ≲ 1e-12·τm"))
    res.append(compare("36×36: ω_c vs Im s of the pseudospectral root at τm",
                       out["sys36_omega_c"], np.array([top.imag]), 1e-9,
                       "Newton-polished root (1e-13) vs brentq-refined ω (1e-12 relative)",
                       rel=True))
    # the trunk model part
    mc = model_checks_15_1(ctx, {k[6:]: v for k, v in out.items() if k.startswith("model_")})
    if mc is None:
        res.append(check_bool("[pending] trunk-model part: margin at the optimum and simulations "
                              "at 0.5/0.75/0.99/1.25·τm", False,
                              detail="not wired yet (model_outputs_15_1/model_checks_15_1); the "
                                     "generic checks above are independent of the model"))
    else:
        res.extend(mc)
    return res
