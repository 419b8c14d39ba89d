"""Scores of every method on every trial, and the summaries built from them.

Per trial (one recording) and method: the worst-direction error (degrees,
best fixed rotation removed: ironfit.metrics), |b - b_true| / field, or the
failure's reason. Summaries over several trials treat a failure as worse
than any number: it sorts last, it is the `worst` as soon as there is one,
and the median once half the trials failed; the failures are also counted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from ironfit import metrics
from ironfit.baselines import Failure, Method
from ironfit.synth import Truth
from suite import Case, true_coverage

WRONG_DEG = 5.0  # a fit that returns more than this is silently wrong for a compass
RANK_DIGITS = 2  # errors are ranked to 2 significant digits: 0.0569 and 0.0571 tie
NEAR_REL, NEAR_ABS_DEG = 0.10, 0.005  # "near best": within 10% (or 0.005 deg) of the best


@dataclass(frozen=True)
class Score:
    """One method on one trial: numbers, or the reason there are none."""

    worst_deg: float | None  # largest direction error, degrees
    b_rel: float | None  # |b - b_true| / field
    reason: str | None = None  # why the method gave no calibration

    @property
    def ok(self) -> bool:
        return self.reason is None

    def sort_key(self) -> float:
        """Failures sort after every number."""
        return math.inf if self.worst_deg is None else self.worst_deg


@dataclass(frozen=True)
class Trial:
    """One recording of a case (one seed) and every method's score on it."""

    case: Case
    seed: int
    coverage: float  # fraction of the 72 bins hit by the truly calibrated samples
    scores: dict[str, Score]  # method name -> score


def score_method(method: Method, samples: np.ndarray, truth: Truth) -> Score:
    """Fit `samples` with `method` and compare with the truth."""
    outcome = method.fit(samples)
    if isinstance(outcome, Failure):
        return Score(None, None, outcome.reason)
    with np.errstate(all="ignore"):
        deg = metrics.worst_direction_error_deg(outcome.a_inv, outcome.b, truth.a, truth.b)
        b_rel = metrics.b_error_relative(outcome.b, truth.b, truth.field)
    if not (math.isfinite(deg) and math.isfinite(b_rel)):
        return Score(None, None, "degenerate")  # a singular A_inv maps directions to nothing
    return Score(deg, b_rel)


def run_trial(case: Case, seed: int, methods: Sequence[Method]) -> Trial:
    """Every method on the case's recording of `seed`: the case's n samples, which each
    method fits, behind the longest warm-up a method takes (the board's: a sensor
    collection of n samples first takes that many more, which only find its gate's
    anchor). Coverage is that of the n samples."""
    extra = max((m.warm_up for m in methods), default=0)
    s = case.generate(seed, extra)
    scores = {m.name: score_method(m, s.mag[extra - m.warm_up :], s.truth) for m in methods}
    return Trial(case, seed, true_coverage(s, extra), scores)


# ---- summaries --------------------------------------------------------------


@dataclass(frozen=True)
class Summary:
    """One method over a set of trials (None = a failure)."""

    trials: int
    median_deg: float | None
    worst_deg: float | None
    median_b_rel: float | None  # over the successful trials
    failures: int
    reasons: dict[str, int]  # failure reason -> trials

    def to_json(self) -> dict[str, object]:
        return {
            "trials": self.trials,
            "median_deg": self.median_deg,
            "worst_deg": self.worst_deg,
            "median_b_rel": self.median_b_rel,
            "failures": self.failures,
            "reasons": self.reasons,
        }


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def summarise(scores: Sequence[Score]) -> Summary:
    if not scores:
        return Summary(0, None, None, None, 0, {})
    keys = np.array([s.sort_key() for s in scores])
    b = [s.b_rel for s in scores if s.b_rel is not None]
    reasons: dict[str, int] = {}
    for s in scores:
        if s.reason is not None:
            reasons[s.reason] = reasons.get(s.reason, 0) + 1
    # With failures as inf, np.median is inf (a failure) once half the trials failed.
    return Summary(
        trials=len(scores),
        median_deg=_finite_or_none(float(np.median(keys))),
        worst_deg=_finite_or_none(float(keys.max())),
        median_b_rel=float(np.median(b)) if b else None,
        failures=int(np.count_nonzero(~np.isfinite(keys))),
        reasons=dict(sorted(reasons.items())),
    )


def case_summaries(
    trials: Sequence[Trial], methods: Sequence[str]
) -> dict[str, dict[str, Summary]]:
    """case name -> method -> Summary over the case's trials (cases in first-seen order)."""
    by_case: dict[str, list[Trial]] = {}
    for t in trials:
        by_case.setdefault(t.case.name, []).append(t)
    return {
        name: {m: summarise([t.scores[m] for t in ts]) for m in methods}
        for name, ts in by_case.items()
    }


@dataclass(frozen=True)
class Standing:
    """A method's place: ranks over the observable trials, failures over all trials."""

    mean_rank: float  # 1 = best on every trial; failures share the last places
    near_best: int  # trials where it was within NEAR_REL of the best
    median_deg: float | None  # observable trials
    worst_deg: float | None
    median_b_rel: float | None
    failures: int  # every trial, unobservable ones included
    wrong: int  # fits that returned more than WRONG_DEG, every trial

    def to_json(self) -> dict[str, object]:
        return {
            "mean_rank": self.mean_rank,
            "near_best": self.near_best,
            "median_deg": self.median_deg,
            "worst_deg": self.worst_deg,
            "median_b_rel": self.median_b_rel,
            "failures": self.failures,
            "wrong": self.wrong,
        }


def ranks(values: np.ndarray) -> np.ndarray:
    """Ranks 1..k of `values`, ties sharing their mean rank (inf ties with inf)."""
    order = np.argsort(values, kind="stable")
    out = np.empty(len(values))
    i = 0
    while i < len(values):
        j = i
        while j + 1 < len(values) and values[order[j + 1]] == values[order[i]]:
            j += 1
        out[order[i : j + 1]] = (i + j) / 2.0 + 1.0
        i = j + 1
    return out


def standings(trials: Sequence[Trial], methods: Sequence[str]) -> dict[str, Standing]:
    observable = [t for t in trials if t.case.observable]
    if not observable:
        raise ValueError("no observable trials to rank the methods on")
    keys = np.array([[t.scores[m].sort_key() for m in methods] for t in observable])
    # Differences in the third digit are noise of the draw, not a better method.
    coarse = np.array([[float(f"{v:.{RANK_DIGITS}g}") for v in row] for row in keys])
    rank_table = np.array([ranks(row) for row in coarse])
    best = keys.min(axis=1)
    near = np.isfinite(best)[:, None] & (keys <= (best * (1 + NEAR_REL) + NEAR_ABS_DEG)[:, None])
    out = {}
    for k, m in enumerate(methods):
        summary = summarise([t.scores[m] for t in observable])
        every = [t.scores[m] for t in trials]
        out[m] = Standing(
            mean_rank=float(rank_table[:, k].mean()),
            near_best=int(np.count_nonzero(near[:, k])),
            median_deg=summary.median_deg,
            worst_deg=summary.worst_deg,
            median_b_rel=summary.median_b_rel,
            failures=sum(1 for s in every if not s.ok),
            wrong=sum(1 for s in every if s.ok and s.sort_key() > WRONG_DEG),
        )
    return out
