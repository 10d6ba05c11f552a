"""The records of a diagnosis: findings, screenings, fits, and the :class:`Diagnosis`
with its JSON round trip (imports no other diagnosis module but :mod:`.selection`)."""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from ..identification.stats import FitStatistics
from ..io.serial import json_ready, load_json, restore, save_json
from .selection import Comparison

FORMAT = "bipanto-diagnosis/1"
NO_PHYSICS_NEEDED = "the baseline model fits to noise — no missing physics is needed"


@dataclass(frozen=True)
class Mismatch:
    """One located disagreement (or test result) between model and recording.

    Attributes
    ----------
    experiment : str
    from_mm, to_mm : float
        Displacement range the finding refers to, mm.
    signal : str
        What was found, in words.
    statistic : float
        The test statistic (see ``signal``).
    p_value : float
        Probability of a statistic at least as extreme under white noise.
    """

    experiment: str
    from_mm: float
    to_mm: float
    signal: str
    statistic: float
    p_value: float


@dataclass
class Screening:
    """Screening evidence for one candidate.

    Attributes
    ----------
    physics
        Candidate name.
    signature
        How ``g`` was obtained (``"dF/dc_e at c_e = 0"`` ...).
    statistic, p_value
        Score statistic ``S`` and its ``χ²(1)`` p-value.
    correlation
        Partial correlation of the residual with the signature (sign: +1 means
        adding the physics with a positive ``β`` reduces the residual).
    implied
        Implied value of the extra parameter from ``β`` (may be empty).
    start
        Start of the refit suggested by the screening.
    evidence
        Further observations in words (e.g. onset vs contact).
    direction_ok
        ``False`` when the physics can act in one direction only (contact adds
        force, a clamp compliance is positive) and the residual asks for the
        other: to first order no amount of it improves on the baseline.
    failure
        Why the screening could not be done (empty when it was).
    step
        Forward step it was screened at (1: against the baseline).
    """

    physics: str
    signature: str
    statistic: float
    p_value: float
    correlation: float
    implied: dict[str, float] = field(default_factory=dict)
    start: dict[str, float] = field(default_factory=dict)
    evidence: list[str] = field(default_factory=list)
    direction_ok: bool = True
    failure: str = ""
    step: int = 1


@dataclass
class ModelFit:
    """One fitted model (the baseline or a candidate).

    Attributes
    ----------
    physics
        ``"baseline"``, or the effects of a joint model (a list of names).
    params
        Final parameters (the paper-cost fit, polished on the dense records).
    varied
        Fitted parameter names.
    cost
        Paper cost ``K`` (eq. 20) at ``params``.
    cost_per_experiment
        ``K_i`` at ``params``.
    stats
        Dense-record statistics (χ², AIC, BIC, hold-outs, standard errors).
    fit
        Summary of the :class:`~bipanto.identification.FitResult` (its own
        optimum ``params``/``cost``, evaluations, solves, status).
    wall_s
        Time spent on this model, s.
    """

    physics: str | list[str]
    params: dict[str, float]
    varied: list[str]
    cost: float
    cost_per_experiment: dict[str, float]
    stats: FitStatistics
    fit: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def extras(self) -> dict[str, float]:
        """Parameters beyond the base stiffnesses."""
        return {k: v for k, v in self.params.items() if k not in ("k_e", "k_r1", "k_r2")}

    @classmethod
    def from_dict(cls, d: dict) -> ModelFit:
        kw = {f.name: d[f.name] for f in fields(cls) if f.name in d}
        kw["stats"] = FitStatistics(**d["stats"])
        return cls(**kw)


@dataclass
class CandidateResult:
    """A candidate's joint refit and its test against the model it extends.

    Attributes
    ----------
    physics
        Candidate name (the term added; ``model.physics`` lists the joint model).
    ok
        The refit ran to the end.
    failure
        Why it did not (exception type and message).
    model
        The refit (``None`` when it failed).
    comparison
        Tests against the model it extends (``None`` when it failed).
    accepted
        Improvement beyond noise, significant extra parameter, better hold-out.
    criterion
        BIC of the refit (``inf`` when it failed).
    wall_s
        Time spent, s.
    needed
        Added to the joint model at its step (and not dropped later).
    note
        Why an accepted candidate is not needed.
    step
        Forward step (1: the baseline extended by this candidate alone).
    form
        Law form chosen by the data (law candidates), else ``""``.
    """

    physics: str
    ok: bool
    failure: str = ""
    model: ModelFit | None = None
    comparison: Comparison | None = None
    accepted: bool = False
    criterion: float = math.inf
    wall_s: float = 0.0
    needed: bool = False
    note: str = ""
    step: int = 1
    form: str = ""

    def to_dict(self) -> dict:
        """JSON-ready, with the headline numbers also at the top level."""
        m = self.model
        return {
            **{f.name: getattr(self, f.name) for f in fields(self)},
            "cost": m.cost if m else math.inf,
            "params": dict(m.params) if m else {},
            "rms_ratio": m.stats.rms_ratio if m else math.inf,
            "model": asdict(m) if m else None,
            "comparison": asdict(self.comparison) if self.comparison else None,
        }

    @classmethod
    def from_dict(cls, d: dict) -> CandidateResult:
        kw = {f.name: d[f.name] for f in fields(cls) if f.name in d}
        kw["model"] = ModelFit.from_dict(d["model"]) if d.get("model") else None
        kw["comparison"] = Comparison(**d["comparison"]) if d.get("comparison") else None
        return cls(**kw)


@dataclass(frozen=True)
class StateRecord:
    """An unphysical state along a baseline path (:class:`~.states.StateFlag` without elements).

    Attributes
    ----------
    experiment : str
    kind : str
        ``"crossing"`` (bars pass through each other), ``"near_contact"``
        (centre-line gap below ``gap_tol``), ``"strain"`` (``|l/l0 − 1|``
        above ``strain_limit``) or ``"rotation"`` (a hinge within
        ``angle_margin`` of folding back, ``|φ|`` or ``|φ − φ0|`` near π).
    from_mm : float
        Displacement of the first flagged state, mm.
    to_mm : float
        Displacement of the last flagged state, mm.
    signal : str
        Description with the worst value.
    value : float
        Worst value along the path (count of crossing pairs, gap mm, strain,
        rad).
    threshold : float
        The limit that was crossed.
    """

    experiment: str
    kind: str
    from_mm: float
    to_mm: float
    signal: str
    value: float
    threshold: float


@dataclass
class Diagnosis:
    """Everything :func:`~bipanto.diagnosis.pipeline.diagnose` found.

    Attributes
    ----------
    dataset
        Data set path.
    experiments
        Experiment names.
    sigma
        Load-cell noise σ per experiment from the record itself, N.
    baseline
        The baseline fit.
    mismatches
        Located force mismatches of the baseline (significant tests and onsets).
    positions
        Node-wise position mismatches (experiments with ``shapes.csv``).
    states
        Unphysical states of the baseline simulation (crossings, near contact, ...).
    screening
        Cheap evidence per candidate and forward step (before refitting).
    candidates
        Refits by forward step, in a step accepted and best (lowest BIC) first,
        failed ones last.
    ranking
        Model names of the first step by criterion, ``"baseline"`` included.
    verdict
        Every effect of the accepted joint model, most important first (``[]``:
        none needed or none helps).
    improved
        The accepted joint fit (``physics`` lists its effects), or the baseline's
        with ``physics == []``.
    conclusion
        What was found and why, in words.
    alpha
        Family-wise significance level (Bonferroni over candidates).
    settings
        Options of the run.
    stages
        Wall time per stage, s.
    wall_s
        Total wall time, s.
    curves
        Experiment -> ``{"u", "measured", "baseline", "improved"}`` at the
        recorded samples (for figures).
    steps
        The forward selection: per step the term added (``-name`` when dropped),
        paper cost, χ², RMS/σ, BIC, χ² drop, F statistic and law form.
    instrument
        ``{experiment: {u_slack (mm), f_offset (N)}}`` of the joint fit's
        instrument effects (empty when none is in).
    unexplained
        ``[{experiment, from_mm, to_mm, signal, rms_ratio[, cells]}]``: what the
        joint fit leaves beyond noise (systematic residual, sudden events).
    forms
        Law candidate of the verdict -> its form.
    partial
        Effects of the verdict that leave systematic residual (see ``unexplained``).
    """

    dataset: str
    experiments: list[str]
    sigma: dict[str, float]
    baseline: ModelFit
    mismatches: list[Mismatch]
    positions: list[Mismatch]
    states: list[StateRecord]
    screening: list[Screening]
    candidates: list[CandidateResult]
    ranking: list[str]
    verdict: list[str]
    improved: ModelFit
    conclusion: str
    alpha: float
    settings: dict[str, Any] = field(default_factory=dict)
    stages: dict[str, float] = field(default_factory=dict)
    wall_s: float = 0.0
    curves: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    steps: list[dict[str, Any]] = field(default_factory=list)
    instrument: dict[str, dict[str, float]] = field(default_factory=dict)
    unexplained: list[dict[str, Any]] = field(default_factory=list)
    forms: dict[str, str] = field(default_factory=dict)
    partial: list[str] = field(default_factory=list)

    @property
    def needs_physics(self) -> bool:
        """Whether some candidate was accepted."""
        return bool(self.verdict)

    @property
    def fits_to_noise(self) -> bool:
        """No candidate needed, and no mismatch located (or the baseline's RMS
        residual within 10 % of the noise: isolated findings that no physics explains)."""
        return (
            not self.verdict
            and not self.unexplained
            and (not self.mismatches or self.baseline.stats.rms_ratio <= 1.1)
        )

    def candidate(self, physics: str, step: int = 1) -> CandidateResult:
        """The refit of one candidate by name at a forward step."""
        for c in self.candidates:
            if c.physics == physics and c.step == step:
                return c
        raise KeyError(f"no candidate {physics!r} (have {', '.join(self.ranking)})")

    def to_dict(self) -> dict:
        """JSON-ready dictionary (non-finite numbers as strings)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["baseline"] = asdict(self.baseline)
        d["improved"] = asdict(self.improved)
        d["candidates"] = [c.to_dict() for c in self.candidates]
        for k in ("mismatches", "positions", "states", "screening"):
            d[k] = [asdict(x) for x in d[k]]
        return {"format": FORMAT, **json_ready(d)}

    @classmethod
    def from_dict(cls, d: dict) -> Diagnosis:
        """Inverse of :meth:`to_dict`."""
        d = restore(d)
        kw = {f.name: d[f.name] for f in fields(cls) if f.name in d}
        kw["baseline"] = ModelFit.from_dict(d["baseline"])
        kw["improved"] = ModelFit.from_dict(d["improved"])
        kw["candidates"] = [CandidateResult.from_dict(c) for c in d["candidates"]]
        kw["mismatches"] = [Mismatch(**m) for m in d["mismatches"]]
        kw["positions"] = [Mismatch(**m) for m in d["positions"]]
        kw["states"] = [StateRecord(**s) for s in d["states"]]
        kw["screening"] = [Screening(**s) for s in d["screening"]]
        return cls(**kw)

    def save(self, path: str | os.PathLike) -> None:
        """Write JSON atomically."""
        save_json(path, FORMAT, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Diagnosis:
        """Read a file written by :meth:`save`."""
        return cls.from_dict(load_json(path, FORMAT, "diagnosis"))

    def report(self) -> str:
        """Human-readable summary."""
        from .report import text_report

        return text_report(self)
