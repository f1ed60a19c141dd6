"""One scenario end to end — port of ``spine_main`` (SPEC §8–§11).

A :class:`Scenario` is a plain value (frozen, hashable, JSON-serialisable); :func:`run_scenario`
is a pure function of it: build the model (lordosis case, load) → Jacobian pieces and equilibrium
constraints at the reference state → optimal activations (≥ 5 seeded starts) → eigenvalues →
delay margin (Chen) → nonlinear delay simulation at 0.99·τm → D(t) and its verdict.
Solver trouble at any step is a reported outcome (``status``/``messages``), never an exception,
and every result carries one verdict from :data:`VERDICTS` (``ScenarioResult.verdict`` and
``verdict_reason``) — the one vocabulary of ``run``, ``study``, the JSON/CSV and the exit status.
Writing the results folder and drawing the plots is :mod:`spine_ref.output`'s job.
"""
from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass, field, fields
import numpy as np

from .errors import SpineRefInputError
from .musclemodel import StiffnessLaw
from .readings import Readings, get_readings


# ---------------------------------------------------------------------------------------------
# future-work scenario values (SPEC §11 "Future work"; issue 12; ASSUMPTIONS.md A-12.x)
LOAD_FRAMES = ("body", "global")
LOAD_KINDS = ("dead", "follower")

#: Representative segmental ranges of motion (deg) per disc 0..5 (T12–L1, L1–L2, L2–L3, L3–L4,
#: L4–L5, L5–S1) — White & Panjabi, Clinical Biomechanics of the Spine (2nd ed., 1990), table of
#: representative lumbar and thoracolumbar ranges: flexion + extension, one-side lateral bending,
#: one-side axial rotation. The ``"rom"`` rule shares a trunk rotation in these proportions
#: (ASSUMPTIONS.md A-12.2).
ROM_WHITE_PANJABI_DEG = {
    "flexion": (12.0, 12.0, 14.0, 15.0, 16.0, 17.0),
    "lateral_bend": (8.0, 6.0, 6.0, 8.0, 6.0, 3.0),
    "twist": (2.0, 2.0, 2.0, 2.0, 2.0, 1.0),
}
POSTURE_RULES = ("rom", "equal")


def _finite(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(v)):
        raise SpineRefInputError(f"must be a finite number, got {v!r}", parameter=name)
    return float(v)


def _vec3(name, v):
    try:
        t = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise SpineRefInputError(f"must be three numbers, got {v!r}", parameter=name) from None
    if len(t) != 3 or not all(math.isfinite(x) for x in t):
        raise SpineRefInputError(f"must be three finite numbers, got {v!r}", parameter=name)
    return t


@dataclass(frozen=True)
class LoadSpec:
    """One external load (SPEC §4; issue 12). Frozen, hashable, JSON-serialisable.

    magnitude_N : N (≥ 0). body : 0..5 the body it acts on (the pelvis, 6, does not move).
    point : (3,) m, point of application — body-fixed coordinates of ``body`` (``frame="body"``,
    as the anatomy, SPEC §3) or global N coordinates at the reference posture (``"global"``:
    attached to ``body`` at that place). kind : ``"dead"`` (fixed direction in N, a weight) or
    ``"follower"`` (direction fixed in ``body``). direction : (3,) direction of the force in N
    at the reference posture (default straight down). A lateral offset d is
    ``point=(d, 0.20, 0.2302)``; two hands are two LoadSpecs."""

    magnitude_N: float
    body: int = 0
    point: tuple = (0.0, 0.20, 0.2302)
    frame: str = "body"
    kind: str = "dead"
    direction: tuple = (0.0, 0.0, -1.0)
    name: str = "load"

    def __post_init__(self):
        m = _finite("loads.magnitude_N", self.magnitude_N)
        if m < 0:
            raise SpineRefInputError(f"must be >= 0 N, got {m}", parameter="loads.magnitude_N")
        object.__setattr__(self, "magnitude_N", m)
        if isinstance(self.body, bool) or self.body not in range(6):
            raise SpineRefInputError(f"must be a moving body 0..5, got {self.body!r}",
                                     parameter="loads.body")
        object.__setattr__(self, "body", int(self.body))
        object.__setattr__(self, "point", _vec3("loads.point", self.point))
        d = _vec3("loads.direction", self.direction)
        if not any(d):
            raise SpineRefInputError("must not be zero", parameter="loads.direction")
        object.__setattr__(self, "direction", d)
        if self.frame not in LOAD_FRAMES:
            raise SpineRefInputError(f"must be one of {LOAD_FRAMES}, got {self.frame!r}",
                                     parameter="loads.frame")
        if self.kind not in LOAD_KINDS:
            raise SpineRefInputError(f"must be one of {LOAD_KINDS}, got {self.kind!r}",
                                     parameter="loads.kind")
        object.__setattr__(self, "name", str(self.name))


@dataclass(frozen=True)
class Posture:
    """Reference posture other than upright (issue 12; ASSUMPTIONS.md A-12.2). Angles in degrees
    of the trunk (body 0) against the pelvis:

    flexion_deg : forward bending (> 0: body 0's top moves anteriorly, +axis 2; q1 = −angle, since
    R1(t)·e3 = (0, −sin t, cos t)). lateral_bend_deg : bending to the right (> 0: towards +axis 1;
    q2 = +angle). twist_deg : axial rotation to the left, counter-clockwise seen from above
    (q3 = +angle). rule : how each total is shared among the six discs — ``"rom"`` in proportion
    to White & Panjabi's representative segmental ranges (:data:`ROM_WHITE_PANJABI_DEG`),
    ``"equal"`` one sixth per disc. The absolute angle of body b (SPEC §1: angles are absolute)
    is the sum of the shares of the discs at and below it (disc b … disc 5).
    per_body_deg : optional 18 absolute angles (q1, q2, q3 of bodies 0..5, deg) given directly
    (then the three totals must be 0)."""

    flexion_deg: float = 0.0
    lateral_bend_deg: float = 0.0
    twist_deg: float = 0.0
    rule: str = "rom"
    per_body_deg: tuple | None = None

    def __post_init__(self):
        for f in ("flexion_deg", "lateral_bend_deg", "twist_deg"):
            v = _finite(f"posture.{f}", getattr(self, f))
            if abs(v) > 60.0:
                raise SpineRefInputError(f"must be within ±60° (segmental ranges of motion), got "
                                         f"{v}", parameter=f"posture.{f}")
            object.__setattr__(self, f, v)
        if self.rule not in POSTURE_RULES:
            raise SpineRefInputError(f"must be one of {POSTURE_RULES}, got {self.rule!r}",
                                     parameter="posture.rule")
        if self.per_body_deg is not None:
            try:
                t = tuple(float(x) for x in self.per_body_deg)
            except (TypeError, ValueError):
                t = ()
            if len(t) != 18 or not all(math.isfinite(x) and abs(x) < 80 for x in t):
                raise SpineRefInputError("must be 18 finite angles (deg, |angle| < 80)",
                                         parameter="posture.per_body_deg")
            if self.flexion_deg or self.lateral_bend_deg or self.twist_deg:
                raise SpineRefInputError("give either per_body_deg or the three totals",
                                         parameter="posture.per_body_deg")
            object.__setattr__(self, "per_body_deg", t)

    @property
    def is_upright(self) -> bool:
        return not any(self.theta_deg())

    def theta_deg(self) -> np.ndarray:
        """The 18 absolute angles (deg), ordered body 0 (q1, q2, q3), body 1, … body 5."""
        if self.per_body_deg is not None:
            return np.array(self.per_body_deg, float)
        th = np.zeros((6, 3))
        for k, (tot, key, sign) in enumerate(((self.flexion_deg, "flexion", -1.0),
                                              (self.lateral_bend_deg, "lateral_bend", 1.0),
                                              (self.twist_deg, "twist", 1.0))):
            w = np.ones(6) if self.rule == "equal" else np.array(ROM_WHITE_PANJABI_DEG[key])
            share = tot * w / w.sum()                       # per disc d = 0..5 (under body d)
            th[:, k] = sign * np.cumsum(share[::-1])[::-1]  # body b: discs b..5
        return th.reshape(18)

    def x_ref(self) -> np.ndarray:
        """Reference state (36,): θ in rad, θ̇ = 0."""
        return np.concatenate([np.deg2rad(self.theta_deg()), np.zeros(18)])

    @property
    def label(self) -> str:
        if self.per_body_deg is not None:
            return "_posture" + format(abs(hash(self.per_body_deg)) % 10**6, "06d")
        parts = [f"{n}{v:g}" for n, v in (("flex", self.flexion_deg), ("bend", self.lateral_bend_deg),
                                          ("twist", self.twist_deg)) if v]
        return ("_" + "_".join(parts) + ("" if self.rule == "rom" else f"_{self.rule}")) if parts else ""


def _listify(o):
    if isinstance(o, dict):
        return {k: _listify(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_listify(v) for v in o]
    return o


def _as_value(cls, v, name):
    if v is None or isinstance(v, cls):
        return v
    if isinstance(v, dict):
        known = {f.name for f in fields(cls)}
        unknown = set(v) - known
        if unknown:
            raise SpineRefInputError(f"unknown fields {sorted(unknown)}; known: {sorted(known)}",
                                     parameter=name)
        return cls(**v)
    raise SpineRefInputError(f"must be a {cls.__name__} or a mapping, got {v!r}", parameter=name)
#: The verdicts of a scenario: code → (meaning, exit status of ``spine-ref run``). Checked in this
#: order (:func:`scenario_verdict`): the first that applies is the verdict. Exit status 0 only for
#: "stable"; 2 is bad input (argparse's and SpineRefInputError's), so verdict codes start at 3.
VERDICTS = {
    "optimisation_infeasible": ("no activation pattern holds the equilibrium with a stable "
                                "Jacobian at τ = 0 (or the optimiser failed); nothing further "
                                "was computed", 8),
    "unstable_at_zero_delay": ("the optimum's linearisation Ji + Jd has an eigenvalue with Re λ "
                               "> 0 at τ = 0 (SPEC §9)", 4),
    "below_reflex_limit": ("delay margin τm < 60 ms: reflexes cannot act this fast, the posture "
                           "counts as unstable (SPEC §9)", 3),
    "simulation_diverging": ("the nonlinear delay simulation at tau_factor·τm diverges (D(t) "
                             "grows, or the state blew up)", 5),
    "simulation_refused": ("the nonlinear delay simulation could not be run or was stopped by "
                           "the integrator (no delayed equilibrium, solver failure, or a delay "
                           "too short to integrate over t_end)", 6),
    "simulation_inconclusive": ("τm ≥ 60 ms but D(t) over t_end neither clearly falls nor "
                                "grows (stability_metrics.stability_trend)", 7),
    "stable": ("stable at τ = 0 with delay margin τm ≥ 60 ms, and D(t) approaching the "
               "equilibrium at tau_factor·τm (or the simulation was not run: the reason says "
               "so)", 0),
}
STABLE = "stable"
#: the simulation is refused when it would need more than this many delay intervals
#: t_end / τ (the method of steps caps every step at τ, so the cost grows like t_end / τ:
#: 1e4 intervals ≈ minutes; the thesis scenario needs 19)
MAX_DELAY_INTERVALS = 10_000
#: Scenario fields refused beyond these magnitudes: outside numerical sense (the Jacobian entries
#: scale with the gains; a gain of 1e6 already gives τm ≈ µs) — units: N, 1/1, 1/1, 1/1, 1/1, s
HARD_LIMITS = {"load_N": 1e6, "q": 1e6, "b": 1e6, "Gp": 1e6, "Gd": 1e6, "t_end": 600.0,
               "tau_factor": 100.0, "disturbance_deg": 45.0, "margin": 1e3}
#: beyond these a scenario runs but carries a warning (far outside the thesis's ranges:
#: load 0–200 N, q 0.9–40, b 2, Gp 10, Gd 0; SPEC §11)
PLAUSIBLE = {"load_N": 2000.0, "q": 1000.0, "b": 100.0, "Gp": 1000.0, "Gd": 100.0}
MAX_STARTS = 1000


def exit_code(verdict: str) -> int:
    """Exit status of ``spine-ref run`` for ``verdict`` (:data:`VERDICTS`)."""
    return VERDICTS[verdict][1]


@dataclass(frozen=True)
class Scenario:
    """Inputs of one run (SPEC §11 defaults: normal lordosis, 200 N at T4, q = 20, b = 2,
    Gp = 10, Gd = 0).

    case : lordosis case name or total lordosis; load_N : N, the magnitude of every load (None:
    the magnitudes in ``forcefile``); q, b : stiffness and damping gains;
    Gp, Gd : reflex gains; n_starts, seed : optimiser starts; t_end : simulated time, s;
    tau_factor : simulated delay / delay margin; disturbance_deg : initial flexion of body 0;
    spread : also compute ``optimum_spread`` — the delay margin of every start that reaches the
    optimum's power (issue 7's non-unique optimum; one more delay margin per such start); False
    skips it (large sweeps: the best start's results are unchanged).
    rtol, atol : DDE tolerances (dde23 defaults); clip_activation : clip α(t) to [0, 1] in the
    simulation (ASSUMPTIONS.md A-9/10.9); margin : stability margin of the optimisation, 1/s;
    disc_stiffness_scale : factor on the disc stiffnesses IKp and IKt of the case (SPEC §6;
    1 = the case's values, bit for bit; a sensitivity factor for sweeps);
    readings : how the OPEN points are read (:class:`spine_ref.readings.Readings`; a set name such
    as ``"spec"``, a dict, or a Readings) — muscle mass, load kind and attachment, what counts as
    stable, disc model, reflex scaling.

    Future-work fields (SPEC §11, issue 12; defaults = the thesis, bit for bit):
    loads : None (the thesis load of the readings at ``load_N``, :func:`scenario_load`) or a tuple
    of :class:`LoadSpec` (then ``load_N`` is not used). posture : None (upright, θ = 0) or a
    :class:`Posture` — equilibrium, Jacobians, optimisation, delay margin and simulation run about
    it; rest lengths x0 are the lengths at that posture, disc moments are measured from the discs'
    own neutral θ = 0 (A-12.2). exclude : muscle names or groups (studies.MUSCLE_GROUPS, e.g.
    "latissimus dorsi") removed from the model — equilibrium, stability constraint and cost (A-12.3).
    stiffness_law : :class:`spine_ref.musclemodel.StiffnessLaw` (constant q, or q_eff(α), A-12.4).
    musclefile, forcefile : paths of the user's anatomy / load spreadsheets (None: the shipped
    ones); ``*_sha256`` the content hash, filled in from the file (given, it must match: a
    recorded result names exactly which anatomy it used).

    Numbers outside numerical sense (:data:`HARD_LIMITS`, negative gains) raise
    :class:`SpineRefInputError`; far outside the thesis's ranges (:data:`PLAUSIBLE`) they are
    accepted with a note in :attr:`warnings`.
    """

    case: str = "normal_58.1"
    load_N: float | None = 200.0
    q: float = 20.0
    b: float = 2.0
    Gp: float = 10.0
    Gd: float = 0.0
    n_starts: int = 5
    seed: int = 0
    t_end: float = 5.0
    simulate: bool = True
    spread: bool = True
    tau_factor: float = 0.99
    disturbance_deg: float = 0.01
    rtol: float = 1e-3
    atol: float = 1e-6
    clip_activation: bool = False
    margin: float = 1e-6
    disc_stiffness_scale: float = 1.0
    readings: Readings = Readings()
    # --- future-work fields (issue 12): keep together, after readings -----------------------
    loads: tuple | None = None
    posture: Posture | None = None
    exclude: tuple = ()
    stiffness_law: StiffnessLaw = StiffnessLaw()
    # --- the user's anatomy and load (issue 9): path and content hash, kept together
    musclefile: str | None = None
    musclefile_sha256: str | None = None
    forcefile: str | None = None
    forcefile_sha256: str | None = None

    def __post_init__(self):
        from .model_parameters import lordosis_case
        if not isinstance(self.case, (str, int, float)) or isinstance(self.case, bool):
            raise SpineRefInputError(f"must be a case name or a total lordosis, got {self.case!r}",
                                     parameter="case")
        object.__setattr__(self, "case", str(self.case))
        lordosis_case(self.case)  # raises a clear error for an unknown case
        if self.load_N is None and self.forcefile is None:
            raise SpineRefInputError("None (the magnitudes of the load sheet) needs a forcefile",
                                     parameter="load_N")
        for name in ("load_N", "q", "b", "Gp", "Gd", "t_end", "tau_factor", "disturbance_deg",
                     "rtol", "atol", "margin", "disc_stiffness_scale"):
            v = getattr(self, name)
            if v is None and name == "load_N":
                continue
            if (isinstance(v, bool) or not isinstance(v, (int, float))
                    or not math.isfinite(v)):
                raise SpineRefInputError(f"must be a finite number, got {v!r}", parameter=name)
            object.__setattr__(self, name, float(v))
        for name in ("load_N", "q", "b", "Gp", "Gd", "margin", "disc_stiffness_scale"):
            if getattr(self, name) is not None and getattr(self, name) < 0:
                why = (" (a negative reflex gain is positive feedback, not a reflex)"
                       if name in ("Gp", "Gd") else "")
                raise SpineRefInputError(f"must be >= 0, got {getattr(self, name):g}{why}",
                                         parameter=name)
        for name in ("t_end", "tau_factor", "rtol", "atol"):
            if getattr(self, name) <= 0:
                raise SpineRefInputError(f"must be > 0, got {getattr(self, name):g}",
                                         parameter=name)
        if self.rtol >= 1:
            raise SpineRefInputError(f"must be < 1 (a relative tolerance), got {self.rtol:g}",
                                     parameter="rtol")
        for name, lim in HARD_LIMITS.items():
            if getattr(self, name) is not None and abs(getattr(self, name)) > lim:
                raise SpineRefInputError(f"|{name}| = {abs(getattr(self, name)):g} is beyond "
                                         f"{lim:g}, outside numerical sense for this model",
                                         parameter=name)
        for name in ("n_starts", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise SpineRefInputError(f"must be an integer, got {v!r}", parameter=name)
        if not 1 <= self.n_starts <= MAX_STARTS:
            raise SpineRefInputError(f"must be between 1 and {MAX_STARTS}, got {self.n_starts}",
                                     parameter="n_starts")
        if not 0 <= self.seed < 2 ** 32:
            raise SpineRefInputError(f"must be between 0 and 2**32 - 1, got {self.seed}",
                                     parameter="seed")
        for name in ("simulate", "spread", "clip_activation"):
            if not isinstance(getattr(self, name), bool):
                raise SpineRefInputError(f"must be true or false, got {getattr(self, name)!r}",
                                         parameter=name)
        object.__setattr__(self, "readings", get_readings(self.readings))
        if self.loads is not None:
            if isinstance(self.loads, (LoadSpec, dict)) or not hasattr(self.loads, "__iter__"):
                raise SpineRefInputError("must be a list of loads (or None)", parameter="loads")
            object.__setattr__(self, "loads", tuple(_as_value(LoadSpec, v, "loads")
                                                    for v in self.loads))
        object.__setattr__(self, "posture", _as_value(Posture, self.posture, "posture"))
        if isinstance(self.exclude, str) or not hasattr(self.exclude, "__iter__"):
            raise SpineRefInputError(f"must be a list of muscle names or groups, got "
                                     f"{self.exclude!r}", parameter="exclude")
        object.__setattr__(self, "exclude", tuple(str(e) for e in self.exclude))
        object.__setattr__(self, "stiffness_law",
                           _as_value(StiffnessLaw, self.stiffness_law, "stiffness_law")
                           or StiffnessLaw())
        for kind in ("musclefile", "forcefile"):
            self._anatomy_file(kind)

    def _anatomy_file(self, kind: str):
        """Resolve ``musclefile``/``forcefile`` to an absolute path and fill or check its hash."""
        import os
        path, given = getattr(self, kind), getattr(self, f"{kind}_sha256")
        if path is None:
            if given is not None:
                raise SpineRefInputError(f"a hash without a {kind}", parameter=f"{kind}_sha256")
            return
        if not isinstance(path, (str, os.PathLike)) or not str(path):
            raise SpineRefInputError(f"must be a path, got {path!r}", parameter=kind)
        p = os.path.abspath(os.fspath(path))
        if not os.path.isfile(p):
            raise SpineRefInputError("file not found" if not os.path.exists(p)
                                     else "is not a file", file=p, parameter=kind)
        from .oracle import sha256
        try:
            digest = sha256(p)
        except OSError as exc:
            raise SpineRefInputError(f"cannot be read ({exc.strerror or exc})", file=p,
                                     parameter=kind) from None
        if given is not None and given != digest:
            raise SpineRefInputError(f"content hash {digest[:12]}… differs from the recorded "
                                     f"{str(given)[:12]}… (the file changed)", file=p,
                                     parameter=f"{kind}_sha256")
        object.__setattr__(self, kind, p)
        object.__setattr__(self, f"{kind}_sha256", digest)

    @property
    def warnings(self) -> tuple[str, ...]:
        """Notes on values accepted but far outside the thesis's ranges (:data:`PLAUSIBLE`)."""
        return tuple(f"{n} = {getattr(self, n):g} is far outside the thesis's range "
                     f"(> {lim:g}); the result may say more about numerics than about a trunk"
                     for n, lim in PLAUSIBLE.items()
                     if getattr(self, n) is not None and getattr(self, n) > lim)

    def to_dict(self) -> dict:
        """The fields as JSON types (tuples as lists, nested values as dicts): equal to its own
        JSON round trip."""
        return _listify(asdict(self))

    @property
    def discs(self) -> bool:
        """Whether the intervertebral discs are on (reading ``disc_model``)."""
        return self.readings.disc_model != "off"

    @property
    def reflex_scaling(self) -> str:
        """What the stiffness and damping terms scale with under reflexes (reading)."""
        return self.readings.reflex_scaling

    @classmethod
    def from_dict(cls, d: dict) -> "Scenario":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise SpineRefInputError(f"unknown scenario fields: {sorted(unknown)}", parameter="scenario")
        return cls(**d)

    @property
    def label(self) -> str:
        rd = "" if self.readings.name == "spec" else f"_{self.readings.name}"
        load = "fileN" if self.load_N is None else f"{self.load_N:g}N"
        nosim = "" if self.simulate else "_nosim"   # a run without D(t) says so in its name
        return (f"{self.case}_{load}_q{self.q:g}_b{self.b:g}_Gp{self.Gp:g}_Gd{self.Gd:g}"
                f"{rd}{self._future_label}{nosim}".replace("/", "-"))

    @property
    def _future_label(self) -> str:
        out = ""
        if self.loads is not None:
            out += "_loads-" + "+".join(f"{ld.magnitude_N:g}N@{ld.body}({','.join(f'{c:g}' for c in ld.point)})"
                                        f"{'' if ld.frame == 'body' else 'g'}{'' if ld.kind == 'dead' else 'f'}"
                                        for ld in self.loads)
        if self.posture is not None:
            out += self.posture.label
        if self.exclude:
            out += "_no-" + "-".join(e.replace(" ", "") for e in self.exclude)
        return out + self.stiffness_law.label

    @property
    def digest(self) -> str:
        """Short hash (12 hex) of every field (readings and anatomy hashes included): two
        scenarios that can give different results never share it."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]

    @property
    def folder_name(self) -> str:
        """Name of the results folder: the readable label plus :attr:`digest`."""
        return f"{self.label}_{self.digest}"


@dataclass
class ScenarioResult:
    """What one scenario gave. ``verdict`` is a code of :data:`VERDICTS` and ``verdict_reason``
    says why, with the numbers; ``status`` names the last step reached ("ok" when every step
    ran without trouble); ``messages`` are notes (warnings included)."""

    scenario: Scenario
    status: str
    verdict: str = "simulation_refused"
    verdict_reason: str = "not run"
    messages: list = field(default_factory=list)
    optimization: object = None
    problem: object = None
    delay: object = None
    simulation: object = None
    eigenvalues: np.ndarray | None = None
    muscle_names: tuple = ()
    timings: dict = field(default_factory=dict)
    #: non-unique optimum: τm and eigenvalues over the starts reaching the optimum
    #: (spine_ref.reproduce.optimum_spread), None when not computed
    optimum_spread: dict | None = None

    @property
    def ok(self) -> bool:
        """True iff every step ran without trouble (``status == "ok"``); whether the posture is
        stable is :attr:`stable`."""
        return self.status == "ok"

    @property
    def stable(self) -> bool:
        return self.verdict == STABLE

    def summary(self) -> str:
        sc = self.scenario
        lines = [f"scenario {sc.label}: {self.verdict} — {self.verdict_reason}"]
        o = self.optimization
        if o is not None:
            lines.append(f"  optimisation: {o.status}; metabolic power {o.power:.4g} W, "
                         f"muscle force {o.muscle_force_sum:.4g} N, max Re λ "
                         f"{o.max_real_eigenvalue:.3g} 1/s, equilibrium residual "
                         f"{o.equilibrium_residual:.2g}")
        d = self.delay
        if d is not None:
            lines.append(f"  delay margin: {d.status}; τm = {d.tau_m:.4g} s"
                         + (" (below the 60 ms reflex limit: counts as unstable)"
                            if d.below_reflex_limit else ""))
        s = self.simulation
        if s is not None:
            reached = f" over {s.t[-1]:.3g} s" if len(s.t) else ""
            trend = (f"; D(t) {s.trend.verdict} (slope of log envelope {s.trend.slope:.3g} 1/s)"
                     if s.trend is not None else "")
            lines.append(f"  simulation: {s.status}; τ = {s.tau:.4g} s{reached}{trend}")
        for m in self.messages:
            lines.append(f"  note: {m}")
        lines.append("  timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in self.timings.items()))
        return "\n".join(lines)

    def to_json(self) -> dict:
        o, d, s = self.optimization, self.delay, self.simulation
        out = {"scenario": self.scenario.to_dict(), "verdict": self.verdict,
               "verdict_reason": self.verdict_reason, "exit_code": exit_code(self.verdict),
               "status": self.status, "messages": list(self.messages), "timings_s": self.timings}
        if o is not None:
            out["optimization"] = {
                "status": o.status, "reason": o.reason, "power_W": _f(o.power),
                "muscle_force_N": _f(o.muscle_force_sum),
                "max_real_eigenvalue": _f(o.max_real_eigenvalue),
                "equilibrium_residual": _f(o.equilibrium_residual),
                "alpha": None if o.alpha is None else dict(zip(self.muscle_names, map(float, o.alpha))),
                "starts": [{"index": st.index, "power_W": _f(st.power), "feasible": st.feasible,
                            "max_real_eigenvalue": _f(st.max_real_eigenvalue),
                            "exit_status": st.exit_status, "message": st.message,
                            "iterations": st.iterations, "time_s": st.time_s} for st in o.starts],
                "seed": o.seed, "method": o.method, "tolerances": o.tolerances}
        if self.eigenvalues is not None:
            out["eigenvalues"] = [[float(z.real), float(z.imag)] for z in self.eigenvalues]
        if d is not None:
            out["delay_margin"] = {"status": d.status, "tau_m_s": _f(d.tau_m),
                                   "omega_c_rad_s": _f(d.omega_c),
                                   "below_reflex_limit": bool(d.below_reflex_limit),
                                   "message": d.message}
        if self.optimum_spread is not None:
            out["optimum_spread"] = self.optimum_spread
        if s is not None:
            tr = s.trend
            out["simulation"] = {"status": s.status, "message": s.message, "tau_s": _f(s.tau),
                                 "t_reached_s": _f(s.t[-1]) if len(s.t) else None,
                                 "verdict": None if tr is None else tr.verdict,
                                 "log_slope": None if tr is None else _f(tr.slope),
                                 "r2": None if tr is None else _f(tr.r2)}
        return out


def _f(x):
    x = float(x)
    return x if math.isfinite(x) else str(x)


def scenario_model(sc: Scenario):
    """The Model of a scenario: lordosis case, discs (reading ``disc_model``), the anatomy of
    ``sc.musclefile`` (checked by :func:`spine_ref.load_musclefile.check_plausible`; default the
    shipped one), and the load of ``sc.forcefile`` or else the thesis load of the readings
    (:func:`scenario_load`), at ``sc.load_N`` — or the loads ``sc.loads`` (:func:`loads_E`) — and
    without the muscles of ``sc.exclude`` (:func:`without_muscles`)."""
    model = _thesis_model(sc)
    if sc.exclude:
        model = without_muscles(model, resolve_exclusions(model.names, sc.exclude))
    if sc.loads is not None:
        from dataclasses import replace
        E, kinds = loads_E(model, sc.loads, scenario_x_ref(sc))
        model = replace(model, E=E, load_kinds=kinds,
                        load_names=tuple(ld.name for ld in sc.loads),
                        load_magnitudes_N=np.array([ld.magnitude_N for ld in sc.loads], float),
                        sources={**model.sources, "forcefile": "Scenario.loads: " + "; ".join(
                            f"{ld.name} {ld.magnitude_N:g} N {ld.kind} on body {ld.body} at "
                            f"{ld.point} ({ld.frame})" for ld in sc.loads)})
    return model


def _thesis_model(sc: Scenario):
    from dataclasses import replace

    from .model import build_model
    from .model_parameters import lordosis_case

    params = lordosis_case(sc.case).replace(IVD=int(sc.discs))
    if sc.disc_stiffness_scale != 1.0:
        params = params.replace(IKp=params.IKp * sc.disc_stiffness_scale,
                                IKt=params.IKt * sc.disc_stiffness_scale)
    musclefile = None
    if sc.musclefile is not None:
        from .load_musclefile import check_plausible, load_musclefile
        musclefile = load_musclefile(sc.musclefile)
        check_plausible(musclefile, params)
    model = build_model(params, musclefile=musclefile, forcefile=sc.forcefile, load_N=sc.load_N)
    if sc.forcefile is not None:   # the user's load sheet is the load: the readings' is not used
        from .load_musclefile import check_coordinate_scale
        pts = np.concatenate([model.E[:, 1:4], model.E[:, 5:8]])
        check_coordinate_scale(pts, [f"{n} ({w})" for w in ("origin", "terminal")
                                     for n in model.load_names],
                               file=sc.forcefile, what="load point",
                               prefixes=[f"{w}_" for w in ("origin", "terminal")
                                         for _ in model.load_names])
        return model
    if sc.loads is not None:   # the loads replace the thesis load
        return model
    E, kind = scenario_load(model, sc.readings)
    if E is None:   # the shipped LoadLift sheet is exactly the spec reading's load
        return model
    return replace(model, E=E, load_kinds=(kind,), load_names=("T4_anterior_load",),
                   load_magnitudes_N=np.full(1, float(sc.load_N)),
                   sources={**model.sources, "forcefile": f"readings {sc.readings.name}: load "
                            f"{sc.readings.load_kind}, {sc.readings.load_anterior_m:g} m anterior "
                            f"from {sc.readings.load_anterior_from}, {sc.readings.load_height_m:g} m"})


def scenario_x_ref(sc: Scenario) -> np.ndarray:
    """Reference state x̄ (36,) of a scenario: θ of ``sc.posture`` (zeros when upright), θ̇ = 0."""
    return np.zeros(36) if sc.posture is None else sc.posture.x_ref()


def scenario_reference(model, sc) -> tuple:
    """(x̄ (36,), x0 (n,) m) of a scenario: the reference state and the rest lengths, i.e. the
    muscle lengths AT the reference posture (SPEC §3; ASSUMPTIONS.md A-12.2). Upright: zeros and
    the cached :func:`spine_ref.musclemodel.rest_lengths` (the thesis, unchanged)."""
    from .musclemodel import rest_lengths

    posture = getattr(sc, "posture", None)
    if posture is None or posture.is_upright:
        return np.zeros(36), rest_lengths(model)
    from .kinematics import kinematics
    from .rotate_anatomy import muscle_lengths

    x_ref = posture.x_ref()
    x0 = np.array(muscle_lengths(model, kinematics(model.params, x_ref))[0], float)
    x0.setflags(write=False)
    return x_ref, x0


def resolve_exclusions(names, exclude) -> tuple:
    """Muscle names (in model order) named by ``exclude``: a muscle name (``"RLatDP"``) or a group
    of spine_ref.studies.MUSCLE_GROUPS (``"latissimus dorsi"``: both sides), case-insensitive.
    Unknown entries raise an error listing the groups."""
    from .studies import MUSCLE_GROUPS, muscle_group

    lower = {n.lower(): n for n in names}
    groups = {g.lower() for g in MUSCLE_GROUPS}
    out = set()
    for e in exclude:
        k = e.strip().lower()
        if k in lower:
            out.add(lower[k])
        elif k in groups:
            out |= {n for n in names if muscle_group(n).lower() == k}
        else:
            raise SpineRefInputError(f"{e!r} is neither a muscle of the model nor a group; groups: "
                                     f"{', '.join(MUSCLE_GROUPS)}", parameter="exclude")
    if len(out) == len(names):
        raise SpineRefInputError("cannot exclude every muscle", parameter="exclude")
    return tuple(n for n in names if n in out)


def without_muscles(model, names):
    """The Model without the muscles ``names`` (rows of M, names, PCSA, path arrays rebuilt): they
    take no part in the equilibrium, the Jacobians, the cost or the simulation (A-12.3)."""
    from dataclasses import replace

    from .model import _path_arrays

    drop = set(names)
    keep = np.array([n not in drop for n in model.names])
    M = np.ascontiguousarray(model.M[keep])
    pts, bods, a, b, mus = _path_arrays(M)
    return replace(model, M=M, names=tuple(n for n, k in zip(model.names, keep) if k),
                   pcsa_cm2=np.asarray(model.pcsa_cm2)[keep].copy(), path_points=pts,
                   path_bodies=bods, seg_a=a, seg_b=b, seg_muscle=mus,
                   sources={**model.sources, "excluded_muscles": tuple(sorted(drop))})


def loads_E(model, loads, x_ref) -> tuple:
    """Legacy E rows (nf, 9) and kinds of ``loads`` (:class:`LoadSpec`) at the reference state
    ``x_ref`` (SPEC §4 layout: the force acts on the origin point towards the terminal point).

    The origin point is the body-fixed point (``frame="body"``) or the global point mapped into
    the body at x̄ (``"global"``). The terminal is 0.1 m along ``direction`` — for a dead load
    mapped into the body at θ = 0, because rotateforce.dead_directions reads a dead load's N
    direction from the θ = 0 posture; for a follower at x̄, where the direction must hold. Both
    are rounded to 1e−12 m as load_forcefile.thesis_load does, so the thesis load written as a
    LoadSpec is the shipped sheet's row exactly."""
    from .kinematics import kinematics

    kin_ref = kinematics(model.params, np.asarray(x_ref, float))
    kin0 = kin_ref if not np.any(x_ref) else kinematics(model.params, np.zeros(36))
    rows, kinds = [], []
    for ld in loads:
        b = ld.body
        R, O = kin_ref.R[b], kin_ref.O[b]
        p = np.array(ld.point) if ld.frame == "body" else R.T @ (np.array(ld.point) - O)
        d = np.array(ld.direction) / np.linalg.norm(ld.direction)
        Rd = kin0.R[b] if ld.kind == "dead" else R
        t = p + Rd.T @ (0.1 * d)
        rows.append([2.0, *np.round(p, 12), float(b), *np.round(t, 12), float(b)])
        kinds.append(ld.kind)
    return np.array(rows, float).reshape(-1, 9), tuple(kinds)


_LOAD_FIELDS = ("load_kind", "load_height_m", "load_anterior_m", "load_anterior_from")
#: the spec reading's load is the shipped sheet ``LoadLift`` (load_forcefile.thesis_load defaults)
_SPEC_LOAD = tuple(getattr(Readings(), f) for f in _LOAD_FIELDS)


def scenario_load(model, rd: Readings):
    """The thesis load of readings ``rd`` (SPEC §4 OPEN; module docstring of spine_ref.readings):
    (E (1, 9) legacy row, Model load kind), or (None, None) when it is the shipped sheet's load.

    The point of application is on body 0 at height ``load_height_m`` along its axis 3; its
    anterior coordinate depends on ``load_anterior_from``; the direction is straight down at the
    reference posture θ = 0 of the case (``terminal`` 0.1 m below). ``towards_pelvis``: the terminal
    point is fixed on the pelvis (body 6) directly below the load at the pelvis origin's height, so
    the force always pulls towards that point (a cable anchored at the pelvis)."""
    from .kinematics import kinematics
    from .load_forcefile import _DIRECTION_SEGMENT_M
    from .readings import RIB1_SOURCE_Y_M

    if tuple(getattr(rd, f) for f in _LOAD_FIELDS) == _SPEC_LOAD:
        return None, None
    h, a = rd.load_height_m, rd.load_anterior_m
    kin0 = kinematics(model.params, np.zeros(36))
    R0, O0 = kin0.R[0], kin0.O[0]
    if rd.load_anterior_from == "body0_axis":
        p = np.array([0.0, a, h])
    elif rd.load_anterior_from == "source_frame":
        p = np.array([0.0, a - RIB1_SOURCE_Y_M, h])
    elif rd.load_anterior_from == "body0_surface":   # anterior face of the elliptic cylinder
        p = np.array([0.0, model.params.lb + a, h])
    elif rd.load_anterior_from == "chest_wall":
        y_front = float(model.path_points[model.path_bodies == 0][:, 1].max())
        p = np.array([0.0, y_front + a, h])
    else:  # "global": at global y = a (the vertical through the pelvis origin), height h on body 0
        P = O0 + R0 @ np.array([0.0, 0.0, h])
        P[1] = a
        p = R0.T @ (P - O0)
    P_N = O0 + R0 @ p
    T_N = P_N - np.array([0.0, 0.0, _DIRECTION_SEGMENT_M])
    if rd.load_kind == "towards_pelvis":
        R6, O6 = kin0.R[6], kin0.O[6]
        T_N = np.array([P_N[0], P_N[1], O6[2]])
        t, tb, kind = R6.T @ (T_N - O6), 6.0, "follower"
    else:
        t, tb, kind = R0.T @ (T_N - O0), 0.0, rd.load_kind
    return np.array([[2.0, *p, 0.0, *t, tb]]), kind


def build_problem(model, sc: Scenario):
    """The optimisation problem of a scenario: equilibrium constraints and the Jacobian pieces at
    the reference state (SPEC §8; ``sc.posture``, :func:`scenario_reference`), muscle masses
    (reading ``muscle_density_kg_m3`` × PCSA × the length of ``muscle_mass_length``, always at
    the upright posture: a muscle's mass does not change when the trunk bends, A-12.2) and fmax.
    The stability constraint counts Ji + Jd (τ = 0, SPEC §8) or, with reading
    ``stability_at_zero_delay = "Ji"``, Ji alone (the reflex not yet acting); the delay analysis
    always uses both parts (:func:`delay_parts`). An activation-dependent ``sc.stiffness_law``
    gives a :class:`spine_ref.jacobians.LawStabilityProblem` (analytic J(α), A-12.4)."""
    from .jacobians import LawStabilityProblem, jacobian_pieces, stiffness_pieces
    from .musclemodel import muscle_masses, rest_lengths
    from .nlcon import StabilityProblem

    rd = sc.readings
    if sc.posture is None or sc.posture.is_upright:
        pieces = jacobian_pieces(model, q=sc.q, b=sc.b, Gp=sc.Gp, Gd=sc.Gd)
    else:
        x_ref, x0 = scenario_reference(model, sc)
        pieces = jacobian_pieces(model, q=sc.q, b=sc.b, Gp=sc.Gp, Gd=sc.Gd, x_ref=x_ref, x0=x0)
    length = None
    if rd.muscle_mass_length == "rest_normal":
        from .model_parameters import lordosis_case
        length = rest_lengths(model.with_params(lordosis_case("normal_58.1").replace(
            IVD=model.params.IVD)))
    masses = muscle_masses(model, density=rd.muscle_density_kg_m3, x0=length)
    delayed = rd.stability_at_zero_delay == "Ji+Jd"
    kw = dict(masses=masses, Aeq=pieces.Aeq, beq=pieces.beq, J0=pieces.J0, Ja=pieces.Ja,
              Jd0=pieces.Jd0 if delayed else None, Jda=pieces.Jda if delayed else None,
              fmax=model.fmax_N, names=model.names)
    if sc.stiffness_law.is_constant:
        problem = StabilityProblem(**kw)
    else:
        problem = LawStabilityProblem(**kw, Js=stiffness_pieces(pieces), q=float(sc.q),
                                      law=sc.stiffness_law)
    return problem, pieces


def delay_parts(problem, pieces, alpha):
    """(Ji, Jd) at activations ``alpha`` for the delay analysis (SPEC §9): from the problem when it
    carries the delayed part (bit-for-bit the matrices the optimiser saw), else Ji from the
    problem when its J is not affine (activation-dependent stiffness) and the rest from the
    pieces."""
    if problem.has_delay:
        return problem.jacobian_parts(alpha)
    if hasattr(problem, "law"):
        return problem.jacobian_parts(alpha)[0], pieces.Jd(alpha)
    return pieces.Ji(alpha), pieces.Jd(alpha)


def run_scenario(sc: Scenario, progress=lambda msg: None) -> ScenarioResult:
    """Run one scenario (see module docstring) and give it its verdict (:func:`scenario_verdict`).

    Never raises for solver trouble: an infeasible optimisation, instability at τ = 0, a
    diverging, failing or refused simulation, or a numerical error inside a solver become a
    verdict with its reason. Bad input (Scenario fields, the user's spreadsheets) raises
    :class:`SpineRefInputError` before anything is computed."""
    from .optimize import optimize
    from .tdinvest import tdinvest

    timings = {}
    t0 = time.perf_counter()
    model = scenario_model(sc)
    res = ScenarioResult(sc, status="ok", muscle_names=model.names)
    res.messages.extend(sc.warnings)

    def finish():
        timings["total"] = time.perf_counter() - t0
        res.timings = timings
        res.verdict, res.verdict_reason = scenario_verdict(res)
        return res

    progress(f"{sc.label}: building Jacobian pieces")
    problem, pieces = build_problem(model, sc)
    res.problem = problem
    timings["jacobian pieces"] = time.perf_counter() - t0

    progress(f"{sc.label}: optimising ({sc.n_starts} starts)")
    t1 = time.perf_counter()
    opt = optimize(problem, n_starts=sc.n_starts, seed=sc.seed, margin=sc.margin)
    res.optimization = opt
    timings["optimisation"] = time.perf_counter() - t1
    if not opt.success:
        res.status = f"no optimum: {opt.status}"
        res.messages.append(opt.reason)
        return finish()
    res.eigenvalues = np.asarray(opt.eigenvalues)

    progress(f"{sc.label}: delay margin")
    t2 = time.perf_counter()
    Ji, Jd = delay_parts(problem, pieces, opt.alpha)
    try:
        with np.errstate(over="raise", invalid="raise"):
            dm = tdinvest(Ji, Jd)
    except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
        res.status = "delay margin failed"
        res.messages.append(f"delay-margin analysis failed: {type(exc).__name__}: {exc}")
        return finish()
    res.delay = dm
    timings["delay margin"] = time.perf_counter() - t2
    if dm.status == "unstable at zero delay":
        res.status = "unstable at zero delay"
        res.messages.append(dm.message)
    from .reproduce import SAME_OPTIMUM_REL, optimum_spread
    if sc.spread:
        t2 = time.perf_counter()
        try:
            res.optimum_spread = optimum_spread(opt, problem, pieces, best_tau=_f(dm.tau_m))
        except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
            res.messages.append(f"spread over the optimum's starts not computed: "
                                f"{type(exc).__name__}: {exc}")
        timings["optimum spread"] = time.perf_counter() - t2
    tr = None if res.optimum_spread is None else res.optimum_spread["tau_m_range_s"]
    if tr and res.optimum_spread["n_same"] > 1 and tr[1] - tr[0] > 1e-3 * abs(tr[1]):
        res.messages.append(f"non-unique optimum: {res.optimum_spread['n_same']} starts reach the "
                            f"power within {SAME_OPTIMUM_REL:g} relative with τm "
                            f"{tr[0]:.4g}…{tr[1]:.4g} s (results.json optimum_spread)")
    if dm.status != "unstable at zero delay" and dm.below_reflex_limit:
        res.messages.append(f"τm = {dm.tau_m:.4g} s < 0.06 s: reflexes cannot act this fast; the "
                            "posture counts as unstable (SPEC §9)")

    if sc.simulate and dm.stable_at_zero_delay:
        tau = sc.tau_factor * dm.tau_m if math.isfinite(dm.tau_m) else 0.1
        if not math.isfinite(dm.tau_m):
            res.messages.append("delay-independent stability: simulated with τ = 0.1 s")
        t3 = time.perf_counter()
        res.simulation = _simulate(model, opt.alpha, sc, tau, Ji, progress)
        timings["simulation"] = time.perf_counter() - t3
        if res.simulation.status != "ok":
            res.status = f"simulation {res.simulation.status}"
            res.messages.append(f"simulation: {res.simulation.message}")
    return finish()


def _simulate(model, alpha, sc: Scenario, tau: float, Ji, progress):
    """spinedyn, with a delay too short to integrate and numerical errors as outcomes
    (status "refused" / "failed") instead of an endless run or an exception."""
    from .spinedyn import SimulationResult, spinedyn

    def refused(status, why):
        e = np.zeros(0)
        return SimulationResult(e, np.zeros((36, 0)), np.zeros(36), tau, status, why, e, e, None,
                                None, math.nan)
    if sc.t_end / tau > MAX_DELAY_INTERVALS:
        return refused("refused", f"τ = {tau:.3g} s over t_end = {sc.t_end:g} s would need "
                       f"{sc.t_end / tau:.3g} delay intervals (> {MAX_DELAY_INTERVALS}, every "
                       "step of the method of steps is at most τ): not simulated")
    progress(f"{sc.label}: nonlinear delay simulation, τ = {tau:.4g} s, {sc.t_end:g} s")
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return spinedyn(model, alpha, sc, tau, Ji=Ji)
    except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
        return refused("failed", f"the integration raised {type(exc).__name__}: {exc}")


def scenario_verdict(res: ScenarioResult) -> tuple[str, str]:
    """(code, reason) of a result — the first of :data:`VERDICTS` (in its order) that applies."""
    o, d, s = res.optimization, res.delay, res.simulation
    if o is None or not o.success:
        why = o.reason if o is not None else "no optimisation was run"
        return "optimisation_infeasible", f"{o.status if o is not None else 'no optimum'}: {why}"
    if d is None:
        return "simulation_refused", ("the delay-margin analysis could not be run: "
                                      + (res.messages[-1] if res.messages else res.status))
    if not d.stable_at_zero_delay:
        return "unstable_at_zero_delay", d.message or "Re λ > 0 at τ = 0"
    if d.below_reflex_limit:
        extra = ""
        if s is not None and s.trend is not None:
            extra = f"; D(t) at {res.scenario.tau_factor:g}·τm: {s.trend.verdict}"
        return "below_reflex_limit", (f"τm = {d.tau_m:.4g} s < {d.tau_min_reflex:g} s: reflexes "
                                      f"cannot act this fast (SPEC §9){extra}")
    margin = ("delay-independent stable" if not math.isfinite(d.tau_m)
              else f"τm = {d.tau_m:.4g} s ≥ {d.tau_min_reflex:g} s")
    if s is None:
        why = " (simulate=False)" if not res.scenario.simulate else ""
        return STABLE, f"{margin}; D(t) not simulated{why}"
    if s.status == "diverged":
        return "simulation_diverging", f"{margin}, but the simulation diverged: {s.message}"
    if s.status != "ok":
        return "simulation_refused", f"{margin}; simulation {s.status}: {s.message}"
    if s.trend is None:
        return "simulation_inconclusive", f"{margin}; too few simulated points for a D(t) trend"
    from .stability_metrics import APPROACHING, DIVERGING
    where = f"at τ = {s.tau:.4g} s over {s.t[-1]:.3g} s (log-envelope slope {s.trend.slope:.3g} 1/s)"
    if s.trend.verdict == DIVERGING:
        return "simulation_diverging", f"{margin}, but D(t) grows {where}"
    if s.trend.verdict == APPROACHING:
        return STABLE, f"{margin}; D(t) approaching equilibrium {where}"
    return "simulation_inconclusive", f"{margin}; D(t) inconclusive {where}: {s.trend.message}"


# ---------------------------------------------------------------------------------------------
# output lives in spine_ref.output (the pipeline computes; the face draws and writes)
from .output import write_results  # noqa: E402,F401  (re-export for existing callers)
