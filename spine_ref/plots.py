"""Plots of a scenario and of the studies (matplotlib, Agg backend; files written atomically)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .files import atomic_write


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save(fig, path: Path):
    atomic_write(Path(path), lambda p: fig.savefig(p, format="png", dpi=120, bbox_inches="tight"))
    _plt().close(fig)


def eigenvalue_plot(ev, title: str, path: Path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.scatter(ev.real, ev.imag, s=18, c="tab:blue")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlabel("Re λ (1/s)")
    ax.set_ylabel("Im λ (rad/s)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    save(fig, path)


def activation_plot(names, alpha, title: str, path: Path):
    """Right vs left activation per muscle (right-side names, mirrored pairs)."""
    plt = _plt()
    names = list(names)
    right = [i for i, n in enumerate(names) if n.startswith("R")]
    left = [names.index("L" + names[i][1:]) for i in right]
    labels = [names[i][1:] for i in right]
    y = np.arange(len(right))
    fig, ax = plt.subplots(figsize=(7, 10))
    ax.barh(y - 0.2, alpha[right], 0.4, label="right")
    ax.barh(y + 0.2, alpha[left], 0.4, label="left")
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("activation α")
    ax.set_title(title)
    ax.legend()
    ax.grid(axis="x", alpha=0.3)
    save(fig, path)


def distance_plot(t, D, D_robust, verdict: str, title: str, path: Path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(t, D, lw=0.8, label="D(t), thesis normalisation")
    ax.semilogy(t, D_robust, lw=0.8, label="D(t), robust normalisation")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("D")
    ax.set_title(f"{title}\n{verdict}")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    save(fig, path)


def scenario_plots(res, folder: Path):
    sc = res.scenario
    if res.eigenvalues is not None:
        eigenvalue_plot(res.eigenvalues, f"eigenvalues of J at the optimum — {sc.label}",
                        folder / "eigenvalues.png")
    o = res.optimization
    if o is not None and o.alpha is not None:
        activation_plot(res.muscle_names, np.asarray(o.alpha),
                        f"optimal activations — {sc.label}\nP = {o.power:.4g} W",
                        folder / "activations.png")
    s = res.simulation
    if s is not None and len(s.t) > 1:
        distance_plot(s.t, s.D, s.D_robust, s.trend.verdict,
                      f"distance from equilibrium, τ = {s.tau:.4g} s — {sc.label}",
                      folder / "D_t.png")
