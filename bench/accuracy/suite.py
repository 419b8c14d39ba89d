"""The accuracy suite: one fixed set of synthetic recordings with a known truth.

This file is the only definition of the suite (docs/ACCURACY.md prints it via
`run_accuracy.py --suite`). The design is one baseline, every other level of
every factor varied alone from it, and the combinations that matter; each
design point (a case) is recorded once per seed (its trials). The same seed
in two cases draws the same soft-iron rotation, the same hard iron (scaled
to the case's range) and, where coverage and n agree, the same orientations
and noise (scaled): common random numbers, so two cases differ by their
factors, not by luck.

Samples are what the board sees: int16 counts, rounded and clipped
(ironfit.synth). Field 6,000 counts = 480 mgauss at +-2 gauss (0.080 mgauss
per count), dip 60 degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from ironfit import coverage, synth

FIELD_COUNTS = 6000.0
INCLINATION_DEG = 60.0
SEEDS = tuple(range(1, 11))  # every case is recorded once per seed (its trials)

# Factor levels. Soft iron: axis lengths (longest : middle : shortest) before
# det-1 normalisation, in a random rotation per seed. "r" has the middle axis
# at sqrt(r) (r = 3 is outside Li-Griffiths k = 4: 4J - I^2 < 0); "3:3:1" is
# the flattened shape of docs/MODELS.md.
COVERAGES = ("sphere", "hemisphere", "band", "yaw")
NOISES = (0.001, 0.005, 0.01, 0.03)  # per-axis standard deviation / field
RATIOS = {
    "1": (1.0, 1.0, 1.0),
    "1.5": (1.5, math.sqrt(1.5), 1.0),
    "2": (2.0, math.sqrt(2.0), 1.0),
    "3": (3.0, math.sqrt(3.0), 1.0),
    "3:3:1": (3.0, 3.0, 1.0),
}
HARD_IRONS = (0.0, 2000.0, 20000.0)  # each axis uniform in +-this, counts
OUTLIERS = (0.0, 0.01)  # fraction of samples with a spike of 1..3 x field
SAMPLES = (100, 1000, 20000)

FACTORS = ("coverage", "noise", "ratio", "hard_iron", "outliers", "n")
LEVELS: dict[str, tuple[object, ...]] = {
    "coverage": COVERAGES,
    "noise": NOISES,
    "ratio": tuple(RATIOS),
    "hard_iron": HARD_IRONS,
    "outliers": OUTLIERS,
    "n": SAMPLES,
}


@dataclass(frozen=True)
class Factors:
    """One level of every factor: what a case is made of."""

    coverage: str  # orientations (ironfit.synth): sphere, hemisphere, band (tilt <= 30), yaw
    noise: float  # per-axis standard deviation / field
    ratio: str  # key of RATIOS
    hard_iron: float  # each axis uniform in +-this, counts
    outliers: float  # fraction of samples with a spike
    n: int  # samples

    def level(self, factor: str) -> object:
        return getattr(self, factor)


BASELINE = Factors(coverage="sphere", noise=0.005, ratio="1.5", hard_iron=2000.0, outliers=0.0,
                   n=1000)

# The combinations that matter, beyond one factor at a time: partial coverage
# and the elongated soft iron under every noise, whether more samples cure
# noise or outliers (a variance falls with n, a bias does not), outliers with partial coverage,
# elongation with partial coverage and with the largest hard iron, outliers with elongation.
COMBINATIONS: tuple[dict[str, object], ...] = (
    *({"coverage": c, "noise": s} for c in ("hemisphere", "band") for s in (0.001, 0.01, 0.03)),
    {"coverage": "yaw", "noise": 0.001},
    *({"ratio": "3", "noise": s} for s in (0.001, 0.01, 0.03)),
    {"ratio": "3:3:1", "noise": 0.03},
    {"outliers": 0.01, "n": 100},
    {"outliers": 0.01, "n": 20000},
    {"outliers": 0.01, "coverage": "hemisphere"},
    {"n": 20000, "noise": 0.01},
    {"n": 20000, "noise": 0.03},
    {"n": 100, "noise": 0.03},
    {"coverage": "hemisphere", "noise": 0.01, "n": 20000},
    {"coverage": "hemisphere", "ratio": "3"},
    {"coverage": "band", "ratio": "3"},
    {"hard_iron": 20000.0, "ratio": "3"},
    # spikes where a sphere band about the data cannot keep them out: an
    # elongated ellipsoid, and partial coverage (docs/MODELS.md, "Outlier gate")
    {"ratio": "3", "outliers": 0.01},
    {"coverage": "hemisphere", "ratio": "3", "outliers": 0.01},
    {"coverage": "band", "outliers": 0.01, "n": 20000},
)

# A level yaw-only recording cannot observe the 3-D truth (the samples lie in
# a plane, and many ellipsoids pass through one ellipse): its cases show who
# says so, and stay out of the overall ranking.
UNOBSERVABLE_COVERAGES = ("yaw",)


def _one_at_a_time() -> list[dict[str, object]]:
    return [
        {factor: level}
        for factor in FACTORS
        for level in LEVELS[factor]
        if level != BASELINE.level(factor)
    ]


DESIGN: tuple[dict[str, object], ...] = ({}, *_one_at_a_time(), *COMBINATIONS)
"""Design points as changes from BASELINE ({} is the baseline itself)."""


@dataclass(frozen=True)
class Case:
    """One design point: its factors, recorded once per seed."""

    name: str  # "base", or the changes from it, e.g. "hemi+noise1%"
    factors: Factors  # BASELINE with the design point's changes
    changes: tuple[str, ...]  # the factors that differ from BASELINE

    @property
    def observable(self) -> bool:
        return self.factors.coverage not in UNOBSERVABLE_COVERAGES

    def options(self, seed: int) -> synth.SynthOptions:
        f = self.factors
        return synth.SynthOptions(
            n=f.n,
            seed=seed,
            field=FIELD_COUNTS,
            inclination_deg=INCLINATION_DEG,
            axes=RATIOS[f.ratio],
            rotation="random",
            max_hard_iron=f.hard_iron,
            noise=f.noise,
            coverage=f.coverage,
            outliers=f.outliers,
        )

    def generate(self, seed: int, lead_in: int = 0) -> synth.Synthetic:
        """The recording of `seed`, behind `lead_in` more samples of the same truth and
        kind (from their own generator: the case's n samples stay what they were)."""
        main = synth.generate(self.options(seed))
        if lead_in == 0:
            return main
        t = main.truth
        lead = synth.generate(replace(
            self.options(seed + LEAD_IN_SEED), n=lead_in,
            soft_iron=tuple(t.soft_iron.ravel().tolist()), hard_iron=tuple(t.b.tolist()),
        ))
        return synth.Synthetic(
            np.vstack([lead.mag, main.mag]), np.vstack([lead.accel, main.accel]),
            np.concatenate([lead.heading_deg, main.heading_deg]), t,
        )


LEAD_IN_SEED = 1_000_000  # the lead-in of seed s is drawn from seed s + this

_SHORT_COVERAGE = {"sphere": "sphere", "hemisphere": "hemi", "band": "band", "yaw": "yaw"}


def level_label(factor: str, level: object) -> str:
    """A level as the tables print it: 0.5%, 20k, 3:3:1, hemi."""
    if isinstance(level, str):
        return _SHORT_COVERAGE.get(level, level)
    assert isinstance(level, (int, float)), f"{factor}: {level!r}"
    if factor in ("noise", "outliers"):
        return f"{level * 100:g}%"
    return f"{level / 1000:g}k" if level >= 1000 else f"{level:g}"


_PREFIX = {"coverage": "", "noise": "noise", "ratio": "ratio", "hard_iron": "hi",
           "outliers": "out", "n": "n"}


def design_name(changes: dict[str, object]) -> str:
    if not changes:
        return "base"
    return "+".join(
        _PREFIX[f] + level_label(f, changes[f]) for f in FACTORS if f in changes
    )


def cases() -> list[Case]:
    """Every design point, baseline first, in DESIGN order."""
    out = []
    for changes in DESIGN:
        for factor, level in changes.items():
            if level not in LEVELS[factor]:
                raise ValueError(f"design point {changes}: {level!r} is not a level of {factor}")
        factors = replace(BASELINE, **changes)
        out.append(Case(design_name(changes), factors, tuple(f for f in FACTORS if f in changes)))
    return out


def one_at_a_time(factor: str) -> list[Case]:
    """The baseline and the cases that change `factor` alone, in level order."""
    chosen = [c for c in cases() if c.changes in ((), (factor,))]
    return sorted(chosen, key=lambda c: LEVELS[factor].index(c.factors.level(factor)))


def true_coverage(s: synth.Synthetic, skip: int = 0) -> float:
    """Fraction of the 72 direction bins the samples after the first `skip` hit,
    calibrated with the truth."""
    t = s.truth
    h = (s.mag[skip:] - t.b) @ np.linalg.inv(t.a).T
    return coverage.coverage_fraction(h)


def describe() -> list[list[str]]:
    """The design table: one row per design point, with each factor's level."""
    rows = []
    for changes in DESIGN:
        f = replace(BASELINE, **changes)
        marks = {k: " *" if k in changes else "" for k in FACTORS}
        levels = [level_label(k, f.level(k)) + marks[k] for k in FACTORS]
        rows.append([design_name(changes), *levels])
    return rows
