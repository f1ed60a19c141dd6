"""Third-party check of the stability analysis (issue 21): the exported ``.osim`` with the muscles'
stiffness and damping (spine_ref.studies.export_osim, ``ExpressionBasedPathForce`` along each muscle's
path) linearised by OpenSim itself, and simulated forward by OpenSim from a small perturbation.

What is the engine's and what is ours: OpenSim evaluates the state derivative (q̇, u̇) of the
exported model (``Model.realizeAcceleration``: its PathActuators, path forces, bushings, load and
gravity); ours are the central differences of that derivative and the map to the port's
coordinates. The port's θ and OpenSim's joint coordinates are related by q_osim = φ(θ),
u = T(θ)·θ̇ with T = ∂q_osim/∂θ (:func:`opensim_model.coordinate_jacobian`, built from the
definition of R_b without spine_ref's kinematics). With x_o = (q, u) and x_p = (θ, θ̇),
ẋ_o = S(x_p)·ẋ_p, S = ∂x_o/∂x_p; differentiating f_o(x_o(x_p)) = S·f_p(x_p) at an equilibrium
(f_p = 0) gives J_o·S = S·J_p, so

    J_port = S⁻¹·J_osim·S,   S = blockdiag(T, T) at θ̇ = 0 (∂(T·θ̇)/∂θ = 0 there),

the same eigenvalues. At the optimum the equilibrium holds to the optimiser's residual
(≈ 5e−8 rad/s²), whose term ∂S/∂x·f is far below the difference error.

Step and tolerance. Central differences D(h) = (f(x + h·e) − f(x − h·e))/2h on the 36 OpenSim
coordinates and speeds, h = :data:`H_LIN` = 1e−5 (rad, rad/s). Error per entry:

* truncation h²/6·|f'''|, estimated from the step itself: D(2h) − D(h) = 3·h²/6·f''' + O(h⁴), so
  h²/6·|f'''| ≈ |D(2h) − D(h)|/3 (taken twice: 2·|D(2h) − D(h)|/3);
* round-off 64·eps·|f|/h, |f| = |M_osim⁻¹|·(|G| + Σ_sources |Q_source|), the magnitudes that
  cancel in u̇ (64 = the K_ROUND of the other OpenSim checks).

h = 1e−5 balances the two on the thesis trunk (measured: truncation ≈ 3e−3, round-off ≈ 1e−3 1/s²
on entries up to 1.7e6 1/s²; h = 1e−4 is truncation-bound at 0.26, h = 1e−7 round-off-bound at
1.3e−3). The port's Jacobian is the Richardson central4 one; its error is estimated by the change
from step 1e−3 to 5e−4. With E the entry-wise sum of both error bounds, first-order perturbation
theory bounds each eigenvalue's change componentwise: |Δλ_i| ≤ |w_i|ᵀ·E·|v_i|/|w_iᴴv_i| (w_i,
v_i the left and right eigenvectors of the port's J; :func:`eigen_match`). That is far tighter
than the normwise κ_i·‖E‖₂ (κ_i = 1/|w_iᴴv_i| for unit vectors), because the largest entries of E
(rows of the stiff, damping-dominated modes, up to 1.7e6 1/s²) sit where the slow modes'
eigenvectors are small. LAPACK's own κ_i·eps·‖J‖ per eig call is added. Eigenvalues are
paired by a minimum-cost assignment on the complex plane (Hungarian, scipy linear_sum_assignment),
not by sorting (sorting by real part swaps near-equal real parts).

Simulations: OpenSim's Manager (CPodes, implicit BDF; accuracy 1e−5) from rest at the reference
posture with one coordinate perturbed by 0.5°: ``body0_y``, the lateral bending of the top body —
the coordinate with the largest weight in the left eigenvector of the port's critical mode (a
lateral bending–twist mode; a sagittal perturbation would not excite it, by symmetry). The
critical mode's amplitude p(t) = wᴴ·x_p(t)/wᴴv (x_p = S⁻¹·x_o, first order) grows as e^{λ₁t} in
the port's linear theory: its mean rate, measured while max |q| ≤ 10·A (the linear regime), is
compared with max Re λ of the port.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from spine_ref.studies.export_osim import scenario_stiffness
from spine_ref.analysis.jacobians import jacobian_pieces
from spine_ref.analysis.optimize import optimize
from spine_ref.model.readings import Readings
from spine_ref.pipeline.spine_main import Scenario, build_problem, scenario_model

from ..registry import check, check_bool
from .opensim_model import EPS, K_ROUND, coordinate_jacobian, evaluate_many

#: Central-difference step of OpenSim's linearisation, rad and rad/s (module docstring).
H_LIN = 1e-5
#: The perturbation of the simulations: coordinate and size (rad).
PERTURBED = "body0_y"
PERTURBATION_RAD = float(np.deg2rad(0.5))
#: Integrator accuracy of the simulations (CPodes).
SIM_ACCURACY = 1e-5
#: Output times of the simulations, s (2 s: the issue's "Done when").
SIM_TIMES = tuple(np.round(np.arange(0.25, 2.0001, 0.25), 2))
#: The rate is measured while the motion stays within this many times the perturbation (the
#: linear regime): up to the last output time with max |q| ≤ LINEAR_RANGE·A in the run at A.
LINEAR_RANGE = 10.0
#: A simulation stops after the first output time with some |q| beyond this (rad), LINEAR_RANGE·A:
#: the rate window of the run at A ends at the output time before that one, and the other runs of
#: the mode hold it too (the run at A/2 reaches a given |q| later; the coarse-accuracy run leaves
#: LINEAR_RANGE·A at an earlier output time only if it is 2× off the run at A there — then the
#: check says so instead of measuring); a run that stopped is beyond the 'falls' limit of 10·A, and
#: a trunk that stands never reaches it. The falling intrinsic-only export is integrated to 1.5 s
#: instead of 2 s, which skips the slowest part of its run (measured: 2.2 s of 4.9 s of CPU at A).
SIM_STOP_RAD = LINEAR_RANGE * PERTURBATION_RAD


def osim_linearisation_requests(h=H_LIN):
    return [("linearisation", (h,))]


def simulation_request(perturbation_rad=PERTURBATION_RAD, times=SIM_TIMES, accuracy=SIM_ACCURACY,
                       stop_above_rad=SIM_STOP_RAD):
    return ("simulate", ({PERTURBED: perturbation_rad}, times, accuracy, stop_above_rad))


def run(jobs, *, isolated=None):
    """[(model, alpha, MuscleStiffness or None, requests)] → their OpenSim results (one
    subprocess for all when isolated; :func:`opensim_model.evaluate_many`)."""
    return [o["results"] for o in evaluate_many(
        [((m, a, st), m.params, req) for m, a, st, req in jobs], isolated=isolated)]


def osim_jacobian_error(params, J_h, J_2h, f_scale, h=H_LIN):
    """Entry-wise error bound (36, 36) of OpenSim's J(h) in the port's coordinates: truncation
    2·|J(2h) − J(h)|/3 (both already mapped) + round-off 64·eps·|f|/h on every entry of J_osim
    mapped by |S⁻¹|·(·)·|S| (module docstring); ``f_scale`` (18,) the cancelling magnitudes of u̇
    in OpenSim's coordinates (the q̇ = u rows are exact)."""
    T = coordinate_jacobian(params, np.zeros(18))
    S = np.zeros((36, 36))
    S[:18, :18] = T
    S[18:, 18:] = T
    R = np.zeros((36, 36))
    R[18:, :] = K_ROUND * EPS * np.asarray(f_scale, float)[:, None] / h
    return 2.0 * np.abs(J_2h - J_h) / 3.0 + np.abs(np.linalg.inv(S)) @ R @ np.abs(S)


def eigen_match(J_port, E_port, J_osim, E_osim) -> dict:
    """Eigenvalues of the port's J and OpenSim's J paired by minimum-cost assignment (Hungarian on
    |λ_i − μ_j|); for each the first-order componentwise bound

        tol_i = |w_i|ᵀ·(E_port + E_osim)·|v_i| / |w_iᴴv_i| + κ_i·72·eps·‖J‖_F

    (|Δλ_i| = |w_iᴴΔJ v_i|/|w_iᴴv_i| + O(‖ΔJ‖²) and |ΔJ| ≤ E entry-wise; the last term LAPACK's
    backward error of two eig calls, κ_i = 1/|w_iᴴv_i| for unit w_i, v_i). Returns a dict:
    lam_port, lam_osim (paired), dlam, tol, kappa (sorted by descending real part), ratio =
    max |Δλ_i|/tol_i, rel = max |Δλ|/ρ(J) (ρ the spectral radius), norm_E = ‖E‖₂,
    abscissa_port, abscissa_osim."""
    lam, vl, vr = scipy.linalg.eig(J_port, left=True, right=True)
    wv = np.abs(np.einsum("ai,ai->i", vl.conj(), vr))
    kappa = 1.0 / wv
    lo = np.linalg.eigvals(J_osim)
    i, j = linear_sum_assignment(np.abs(lam[:, None] - lo[None, :]))
    lo = lo[j[np.argsort(i)]]
    E = np.abs(E_port) + np.abs(E_osim)
    first = np.einsum("ai,ab,bi->i", np.abs(vl), E, np.abs(vr)) / wv
    nJ = float(np.linalg.norm(J_port, "fro"))
    tol = first + kappa * 72 * EPS * nJ
    d = np.abs(lo - lam)
    order = np.lexsort((-lam.imag, -lam.real))
    return {"lam_port": lam[order], "lam_osim": lo[order], "dlam": d[order], "tol": tol[order],
            "kappa": kappa[order], "ratio": float(np.max(d / tol)),
            "rel": float(np.max(d) / np.max(np.abs(lam))), "norm_E": float(np.linalg.norm(E, 2)),
            "abscissa_port": float(lam.real.max()), "abscissa_osim": float(lo.real.max())}


def critical_mode(J_port):
    """(λ₁, w/(wᴴv)) of the port's J: the eigenvalue of largest real part and its left
    eigenvector scaled so that p = wᴴx is the mode's amplitude."""
    lam, vl, vr = scipy.linalg.eig(J_port, left=True, right=True)
    k = int(np.argmax(lam.real))
    w = vl[:, k] / np.conj(vl[:, k].conj() @ vr[:, k])
    return complex(lam[k]), w


def mode_amplitude(params, J_port, Q, U):
    """p(t) (len(Q),) the critical mode's amplitude along OpenSim's trajectory (q, u rows), in the
    port's coordinates by the first-order map x_p = S⁻¹·x_o at θ = 0; and λ₁."""
    T = coordinate_jacobian(params, np.zeros(18))
    lam1, w = critical_mode(J_port)
    X = np.hstack([np.linalg.solve(T, np.asarray(Q).T).T, np.linalg.solve(T, np.asarray(U).T).T])
    return X @ w.conj(), lam1


# ---- the checks of task 12.5 ------------------------------------------------------------------
#: Coarser accuracy of the integrator-error estimate of the simulations.
SIM_ACCURACY_COARSE = 1e-4
MODES = (("reflex", "default export (Ji + Jd: Bergmark q, b + reflex Gp, Gd at τ = 0)"),
         ("intrinsic", "intrinsic-only export (Ji: Bergmark q, b)"))


def port_jacobians(model, scenario, alpha):
    """The port's side of the comparison at ``alpha``: ({mode: J}, {mode: its error estimate})
    with J the Richardson central4 Jacobian (step 5e−4) — Ji + Jd for ``reflex``, Ji for
    ``intrinsic`` — and the error its change from step 1e−3."""
    sc = scenario
    c4 = [jacobian_pieces(model, sc.q, sc.b, sc.Gp, sc.Gd, method="central4", step=h)
          for h in (1e-3, 5e-4)]
    J = {"reflex": c4[1].J(alpha), "intrinsic": c4[1].Ji(alpha)}
    E = {"reflex": np.abs(J["reflex"] - c4[0].J(alpha)),
         "intrinsic": np.abs(J["intrinsic"] - c4[0].Ji(alpha))}
    return J, E


def stability_runs(model, scenario, alpha, *, isolated=None) -> dict:
    """{mode: (J(h), J(2h), f_scale, [(q, u) of the simulations at A, A/2 (accuracy 1e−5) and A
    (accuracy 1e−4)])} for the default and the intrinsic-only export of ``scenario`` at ``alpha``
    — one OpenSim subprocess for all when isolated."""
    A = PERTURBATION_RAD
    req = (osim_linearisation_requests()
           + [simulation_request(A), simulation_request(A / 2),
              simulation_request(A, accuracy=SIM_ACCURACY_COARSE)])
    jobs = [(model, alpha, scenario_stiffness(scenario, model, alpha, mode), req)
            for mode, _ in MODES]
    out = {}
    for (mode, _), r in zip(MODES, run(jobs, isolated=isolated)):
        (Jh, J2h, fs), *sims = r
        out[mode] = (Jh, J2h, fs, sims)
    return out


def rate_window(sim, A) -> int:
    """Index of the last output time at which max |q| ≤ LINEAR_RANGE·A in ``sim`` = (q, u)
    (at least the first)."""
    qmax = np.abs(np.asarray(sim[0])).max(axis=1)
    inside = np.flatnonzero(qmax <= LINEAR_RANGE * A)
    return int(inside[-1]) if inside.size else 0


def mode_rate(params, J_port, sim, A, k=None):
    """Mean growth rate ln|p(t_k)/p(0)|/t_k (1/s) of the port's critical mode along the
    simulation ``sim`` = (q, u) that started from rest with PERTURBED = A; t_k = SIM_TIMES[k]
    (default the last output time)."""
    Q, U = sim
    k = len(sim[0]) - 1 if k is None else int(k)
    p, lam1 = mode_amplitude(params, J_port, Q, U)
    q0 = np.zeros((1, 18))
    q0[0, 1] = A              # body0_y is coordinate 1 (body 0: x, y, z)
    p0, _ = mode_amplitude(params, J_port, q0, np.zeros((1, 18)))
    return float(np.log(abs(p[k]) / abs(p0[0])) / SIM_TIMES[k]), lam1


def opensim_checks_12_5(params, runs, J_port, E_port) -> list:
    """Task 12.5's third-party checks on OpenSim (module docstring): ``runs`` of
    :func:`stability_runs`; ``J_port`` {mode: the port's J at the optimum (central4)}, ``E_port``
    {mode: its entry-wise error estimate}."""
    res = []
    A = PERTURBATION_RAD
    for mode, label in MODES:
        Jh, J2h, fs, (s_a, s_half, s_coarse) = runs[mode]
        em = eigen_match(J_port[mode], E_port[mode], Jh, osim_jacobian_error(params, Jh, J2h, fs))
        res.append(check(
            f"OpenSim 4.6 linearisation of the {label} vs the port's eigenvalues, "
            "max_i |Δλ_i| / tol_i (paired by minimum-cost assignment)", em["ratio"], 1.0,
            "tol_i = |w_i|ᵀ·E·|v_i|/|w_iᴴv_i| + κ_i·72·eps·‖J‖_F: first-order eigenvalue "
            "perturbation by the entry-wise error bound E of both Jacobians — OpenSim's central "
            "differences "
            f"(h = {H_LIN:g} rad, rad/s): truncation 2·|D(2h) − D(h)|/3 + round-off "
            "64·eps·|f|/h (|f| the cancelling magnitudes of u̇); the port's central4: its change "
            "from step 1e-3 to 5e-4",
            detail=f"max |Δλ| = {em['dlam'].max():.3g} 1/s = {em['rel']:.2g} of the spectral "
                   f"radius {np.abs(em['lam_port']).max():.4g} 1/s; ‖E‖₂ = {em['norm_E']:.3g} "
                   f"1/s²; max Re λ: port {em['abscissa_port']:.6g}, OpenSim "
                   f"{em['abscissa_osim']:.6g} 1/s (critical κ = {em['kappa'][0]:.3g}, tol "
                   f"{em['tol'][0]:.2g} 1/s)"))
        k = rate_window(s_a, A)
        short = min(len(s_half[0]), len(s_coarse[0])) <= k
        if short:   # cannot happen within the runs' accuracy (SIM_STOP_RAD); a result, not a crash
            res.append(check_bool(
                f"OpenSim forward simulations of the {label} reach the rate window of the run at A",
                False, detail=f"the window ends at t = {SIM_TIMES[k]:g} s; the runs at A/2 and at "
                              f"accuracy 1e-4 stopped after {len(s_half[0])} and "
                              f"{len(s_coarse[0])} output times"))
            continue
        r, lam1 = mode_rate(params, J_port[mode], s_a, A, k)
        r_half, _ = mode_rate(params, J_port[mode], s_half, A / 2, k)
        r_coarse, _ = mode_rate(params, J_port[mode], s_coarse, A, k)
        tol = 2 * abs(r - r_half) + abs(r_coarse - r)
        res.append(check(
            f"OpenSim forward simulation of the {label}, 2 s from a 0.5° perturbation of "
            f"{PERTURBED}: growth rate of the port's critical mode vs its max Re λ",
            abs(r - lam1.real), tol,
            "2·|r(A) − r(A/2)| + |r(accuracy 1e-4) − r(1e-5)|: the nonlinear error of the rate is "
            "O(A²) (the lateral mode's equations are odd in its amplitude, sagittal symmetry), "
            "so ≈ 4/3·|r(A) − r(A/2)| (2× also covers an O(A) error), plus the integrator's; "
            f"measured up to the last output time with max |q| ≤ {LINEAR_RANGE:g}·A (linear "
            "regime)",
            detail=f"rate over 0–{SIM_TIMES[k]:g} s {r:.6g} 1/s (A/2: {r_half:.6g}; accuracy "
                   f"1e-4: {r_coarse:.6g}); port max Re λ = {lam1.real:.6g} 1/s"))
        qmax = np.abs(s_a[0]).max(axis=1)
        shown = (f"max |q(t)| at t = {', '.join(f'{t:g}' for t in SIM_TIMES[:len(qmax)])} s: "
                 + ", ".join(f"{np.rad2deg(v):.3g}°" for v in qmax)
                 + (f" (stopped beyond {SIM_STOP_RAD / A:g} × the perturbation)"
                    if len(qmax) < len(SIM_TIMES) else ""))
        if mode == "reflex":
            res.append(check_bool(
                f"the {label} stands in OpenSim: max |q| over 2 s ≤ 2 × the 0.5° perturbation "
                "(the port: max Re λ ≈ 0 — the optimum sits on the stability constraint)",
                bool(qmax.max() <= 2 * A and len(qmax) == len(SIM_TIMES)),
                detail=shown))
        else:
            res.append(check_bool(
                f"the {label} falls in OpenSim: max |q| at the last output time (2 s, or where "
                f"the run stopped beyond {SIM_STOP_RAD / A:g} × the perturbation) ≥ 10 × the 0.5° "
                f"perturbation (the port: max Re λ = {lam1.real:.3g} 1/s, e^(2λ) = "
                f"{np.exp(2 * lam1.real):.3g})",
                bool(qmax[-1] >= 10 * A),
                detail=shown))
    return res


# ---- the figures of docs/opensim.md ("Stability in OpenSim") ----------------------------------
def stability_report() -> str:
    """Markdown: task 12.5's OpenSim checks on the optimum (5 seeded starts, as the verification
    report) of the thesis scenario and of the same scenario without discs (reading
    disc_model = off): the eigenvalue agreement per export and the simulations."""
    eig = ["| scenario | export | port's max Re λ (1/s) | OpenSim's max Re λ (1/s) | max abs. Δλ "
           "(1/s) | relative to the spectral radius | max Δλ_i / tol_i |",
           "|---|---|---|---|---|---|---|"]
    sim = ["| scenario | export | max abs. q (°) at " + ", ".join(f"{t:g}" for t in SIM_TIMES)
           + " s | rate measured over 0 to | critical mode's rate, A = 0.5° (1/s) | A = 0.25° | "
           "port's max Re λ |", "|---|---|---|---|---|---|---|"]
    for label, sc in (("thesis", Scenario()),
                      ("discs off", Scenario(readings=Readings(name="nodiscs",
                                                               disc_model="off")))):
        model = scenario_model(sc)
        problem, _ = build_problem(model, sc)
        a = optimize(problem, n_starts=sc.n_starts, seed=sc.seed, margin=sc.margin).alpha
        J, E = port_jacobians(model, sc, a)
        runs = stability_runs(model, sc, a)
        for mode, _ in MODES:
            Jh, J2h, fs, sims = runs[mode]
            em = eigen_match(J[mode], E[mode], Jh,
                             osim_jacobian_error(model.params, Jh, J2h, fs))
            eig.append(f"| {label} | {mode} | {em['abscissa_port']:.3g} | "
                       f"{em['abscissa_osim']:.3g} | {em['dlam'].max():.2g} | {em['rel']:.2g} "
                       f"(ρ = {np.abs(em['lam_port']).max():.3g} 1/s) | {em['ratio']:.2g} |")
            qmax = np.rad2deg(np.abs(sims[0][0]).max(axis=1))
            qmax = np.r_[qmax, np.full(len(SIM_TIMES) - len(qmax), np.nan)]   # stopped: "nan"
            k = rate_window(sims[0], PERTURBATION_RAD)
            r, lam1 = mode_rate(model.params, J[mode], sims[0], PERTURBATION_RAD, k)
            r2, _ = mode_rate(model.params, J[mode], sims[1], PERTURBATION_RAD / 2, k)
            sim.append(f"| {label} | {mode} | "
                       + ", ".join("—" if np.isnan(v) else f"{v:.3g}" for v in qmax)
                       + f" | {SIM_TIMES[k]:g} s | {r:.4g} | {r2:.4g} | {lam1.real:.4g} |")
    return "\n".join(eig + [""] + sim)


__all__ = ["opensim_checks_12_5", "stability_runs", "mode_rate", "H_LIN", "PERTURBED",
           "PERTURBATION_RAD", "SIM_ACCURACY", "SIM_TIMES", "run", "osim_jacobian_error",
           "eigen_match", "critical_mode", "mode_amplitude", "osim_linearisation_requests",
           "simulation_request", "rate_window", "LINEAR_RANGE", "port_jacobians"]


if __name__ == "__main__":      # python -m verification_tasks.references.opensim_stability
    print(stability_report())
