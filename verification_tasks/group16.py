"""Group 16 — nonlinear verification (task 16.1; spinedyn.mlx with dde23 — SPEC §10).

Generic, model-independent part (this file, done):
  * the DDE solver (spine_ref.dde.solve_dde, dde23 defaults RelTol 1e−3 / AbsTol 1e−6) against
    exact method-of-steps solutions: ẋ = −x(t − 1) with unit history (piecewise polynomials), a
    scalar ẋ = a x + b x(t − τ) done symbolically in sympy, and a 36-state linear system by the
    block-expm form of the method of steps (verification_tasks/references/linear_dde_exact.py);
  * D(t) of SPEC §10 against the formula written out here, and the trend on a linear 36-state
    trunk-like system simulated at 0.5·τm (D must fall) and 1.25·τm (D must grow).

Model part (NOT done yet — ``model_outputs_16_1`` / ``model_checks_16_1``): the nonlinear trunk
model simulated for 5 s after a 0.01° disturbance of body 0 at 0.99·τm (and 0.5/0.75/1.0/1.25),
D(t) approaching equilibrium. Until it is wired the task carries a failing "[pending] …" check.
"""
from __future__ import annotations

import math

import numpy as np

from spine_ref.dde import solve_dde
from spine_ref.stability_metrics import distance_from_equilibrium, stability_trend
from spine_ref.tdinvest import tdinvest
from verification_tasks.references.linear_dde_exact import (linear_exact, scalar_exact,
                                                            trunk_like_delay_system,
                                                            unit_delay_decay)

from .registry import check_bool, compare, task

# Global error allowance for the solver: 10 × (atol + rtol·max|x|). Each RK step keeps its local
# error below atol + rtol·|x|; on these stable problems the accumulated error measured ≤ 4× that
# (docs/delay_analysis.md), 10× is the stated safety factor.
SAFETY = 10.0
T_UNIT = np.linspace(0, 10, 201)
T_SCAL = np.linspace(0, 6, 61)
T_36 = np.linspace(0, 4, 41)


def _sys36():
    rng = np.random.default_rng(5)
    n = 36
    A = -np.eye(n) + 0.3 * rng.standard_normal((n, n)) / np.sqrt(n)
    B = 0.5 * rng.standard_normal((n, 6)) @ rng.standard_normal((6, n)) / n
    return A, B, rng.standard_normal(n)


def _pipeline(ctx, factor):
    def run():
        Ji, Jd = trunk_like_delay_system()
        tm = ctx.memo(("15.1", "tdinvest36"), lambda: tdinvest(Ji, Jd)).tau_m
        x0 = np.zeros(36)
        x0[0] = math.radians(0.01)
        return solve_dde(lambda t, x, xd: Ji @ x + Jd @ xd, (0.0, 20.0), np.zeros(36),
                         factor * tm, y0=x0)
    return ctx.memo(("16.1", "pipeline", factor), run)


# ---- hook for the trunk model ------------------------------------------------------------------
def model_outputs_16_1(ctx) -> dict[str, np.ndarray] | None:
    """TODO(model): simulate the nonlinear trunk model (spinedyn) with solve_dde at
    0.5/0.75/0.99/1.0/1.25·τm for 5 s after a 0.01° disturbance of body 0; return t, X, D(t)
    (thesis and robust variants) and the trend slopes. Return None while not wired."""
    return None


def model_checks_16_1(ctx, out: dict) -> list | None:
    """TODO(model): D(t) approaching equilibrium at 0.99·τm (and below), growing at 1.25·τm;
    the linearised simulation agrees with the nonlinear one for the 0.01° disturbance.
    Return None while not wired."""
    return None


@task("16.1", kind="closed form",
      reference="exact method-of-steps solutions of linear DDEs (piecewise polynomial, sympy "
                "symbolic, block-expm for 36 states); D(t) formula written out; D trend of a "
                "linear 36-state system below/above its delay margin")
def outputs_16_1(ctx) -> dict[str, np.ndarray]:
    out = {}
    r = solve_dde(lambda t, x, xd: -xd, (0.0, 10.0), [1.0], 1.0)
    out["unit_x"] = r.sol(T_UNIT)[0]
    r = solve_dde(lambda t, x, xd: -0.5 * x - 1.5 * xd, (0.0, 6.0), [1.0], 0.7)
    out["scalar_x"] = r.sol(T_SCAL)[0]
    A, B, h = _sys36()
    r = solve_dde(lambda t, x, xd: A @ x + B @ xd, (0.0, 4.0), h, 0.5)
    out["sys36_x"] = r.sol(T_36)
    for f in (0.5, 1.25):
        r = _pipeline(ctx, f)
        D = distance_from_equilibrium(r.t, r.y, np.zeros(36))
        out[f"pipeline_{f}_t"] = r.t
        out[f"pipeline_{f}_D"] = D
        out[f"pipeline_{f}_slope"] = np.array([stability_trend(r.t, D, n_windows=8,
                                                               skip_first=3).slope])
    m = model_outputs_16_1(ctx)
    if m:
        out.update({"model_" + k: v for k, v in m.items()})
    return out


@outputs_16_1.checks
def checks_16_1(ctx, out) -> list:
    res = []
    tol = SAFETY * (1e-6 + 1e-3 * 1.0)
    why = "10 × (AbsTol 1e−6 + RelTol 1e−3 · max|x| = 1): dde23 defaults, stated safety factor"
    res.append(compare("ẋ = −x(t−1), h = 1 vs piecewise polynomial", out["unit_x"],
                       unit_delay_decay(T_UNIT), tol, why))
    res.append(compare("ẋ = −x/2 − 3/2·x(t−0.7), h = 1 vs sympy method of steps",
                       out["scalar_x"], scalar_exact("-1/2", "-3/2", "7/10", "1", T_SCAL),
                       tol, why))
    A, B, h = _sys36()
    X = linear_exact(A, B, 0.5, T_36, h)
    res.append(compare("36-state linear DDE vs block-expm method of steps", out["sys36_x"], X,
                       SAFETY * (1e-6 + 1e-3 * np.abs(X).max()),
                       "10 × (AbsTol + RelTol·max|x|), dde23 defaults"))
    for f, sign in ((0.5, -1), (1.25, +1)):
        t, D = out[f"pipeline_{f}_t"], out[f"pipeline_{f}_D"]
        r = _pipeline(ctx, f)
        dev = r.y                                       # x̄ = 0
        w = np.diff(t)
        mean = (0.5 * (dev[:, 1:] + dev[:, :-1]) * w).sum(axis=1) / (t[-1] - t[0])
        keep = np.any(dev != 0, axis=1)
        D_ref = np.sqrt(np.sum((dev[keep] / np.abs(mean[keep])[:, None]) ** 2, axis=0))
        res.append(compare(f"D(t) at {f}·τm vs SPEC §10 formula (time means)", D, D_ref, 1e-12,
                           "same arithmetic in another order: a few eps relative to max D",
                           rel=True))
        # independent trend rule: peak of D in the last quarter vs in the second quarter
        q = (t - t[0]) / (t[-1] - t[0])
        late, mid = D[q >= 0.75].max(), D[(q >= 0.25) & (q < 0.5)].max()
        trend_ok = (late < mid) if sign < 0 else (late > mid)
        slope = float(out[f"pipeline_{f}_slope"][0])
        res.append(check_bool(
            f"linear 36-state system at {f}·τm: D {'falls' if sign < 0 else 'grows'}",
            bool(trend_ok and np.sign(slope) == sign),
            detail=f"max D last quarter {late:.4g} vs second quarter {mid:.4g}; "
                   f"envelope slope {slope:.4g} 1/s (20 s run, see docs/delay_analysis.md)"))
    mc = model_checks_16_1(ctx, {k[6:]: v for k, v in out.items() if k.startswith("model_")})
    if mc is None:
        res.append(check_bool("[pending] trunk-model part: nonlinear simulation at 0.99·τm "
                              "approaches equilibrium (and 0.5/0.75/1.0/1.25·τm)", False,
                              detail="not wired yet (model_outputs_16_1/model_checks_16_1); "
                                     "the generic checks above are independent of the model"))
    else:
        res.extend(mc)
    return res
