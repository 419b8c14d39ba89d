"""Heading benchmark: tilt-compensated heading of a misaligned magnetometer, without and
with the accelerometer alignment (ironfit.align; docs/MODELS.md, "Accelerometer
alignment (host)").

Run: .venv/bin/python bench/heading/run_heading.py   (make bench-heading)
     ... --out DIR      write RESULTS.md / results.json there (default: this folder)
     ... --engine E     c (the C core, ironfit.core.fit; the default when built) or numpy

Each case is one synthetic recording per seed (ironfit.synth: 1,000 samples,
soft iron 1.5 : 1.22 : 1 in a random rotation, hard iron up to +-2,000 counts,
field 6,000 counts, dip 60 degrees), its magnetometer chip rotated by the
case's misalignment about a random axis. Per trial: the plain calibration (the
fit's symmetric A_inv) and the aligned one (R A_inv, R estimated from the same
recording's accelerometer), each scored by
  - heading RMS and worst error over the recording's samples, degrees (body +x
    within 45 degrees of level: ironfit.metrics.heading_error), and
  - the worst error of a 90-degree turn on a level table (the tutorial's
    complaint "a 90 degree turn reads as 80" is 10 here:
    ironfit.metrics.level_turn_error_deg),
and the alignment by the angle between the estimated and the true rotation.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from ironfit import align, metrics, reference, synth
from ironfit.errors import CoreLibraryError
from ironfit.result import FitResult

HERE = Path(__file__).resolve().parent
FORMAT = "ironfit-heading-bench/1"
SEEDS = tuple(range(1, 11))
N_SAMPLES = 1000
FIELD_COUNTS = 6000.0
INCLINATION_DEG = 60.0
AXES = (1.5, math.sqrt(1.5), 1.0)  # the accuracy suite's baseline soft iron
MAX_HARD_IRON = 2000.0  # counts
TURN_DEG = 90.0

Fit = Callable[[np.ndarray], FitResult]


@dataclass(frozen=True)
class Case:
    coverage: str  # ironfit.synth coverage
    noise: float  # magnetometer noise per axis / field
    misalignment_deg: float  # the chip's rotation against the accelerometer, degrees

    @property
    def name(self) -> str:
        return f"{self.coverage} noise {self.noise * 100:g}% mis {self.misalignment_deg:g} deg"

    def options(self, seed: int) -> synth.SynthOptions:
        return synth.SynthOptions(
            n=N_SAMPLES,
            seed=seed,
            field=FIELD_COUNTS,
            inclination_deg=INCLINATION_DEG,
            axes=AXES,
            max_hard_iron=MAX_HARD_IRON,
            noise=self.noise,
            coverage=self.coverage,
            misalignment_deg=self.misalignment_deg,
        )


# The level yaw-only rows show the refusal: nothing there can fix a rotation about gravity.
CASES: tuple[Case, ...] = (
    *(
        Case(coverage, noise, mis)
        for coverage in ("sphere", "hemisphere")
        for noise in (0.005, 0.03)
        for mis in (0.0, 2.0, 5.0, 10.0)
    ),
    Case("yaw", 0.005, 0.0),
    Case("yaw", 0.005, 5.0),
)


@dataclass(frozen=True)
class Trial:
    """One recording: plain and aligned heading errors (degrees), or why there are none."""

    case: str
    seed: int
    plain_rms_deg: float | None
    plain_worst_deg: float | None
    plain_turn_deg: float | None
    aligned_rms_deg: float | None = None
    aligned_worst_deg: float | None = None
    aligned_turn_deg: float | None = None
    alignment_error_deg: float | None = None  # angle of R_est^T Q_true
    refused: str | None = None  # the fit's status or the AlignmentError reason


def engine_fit(engine: str) -> Fit:
    """The plain calibration: the C core (float32, what the board runs) or the NumPy reference."""
    if engine == "c":
        from ironfit import core

        core.library()  # CoreLibraryError now rather than per trial
        return lambda m: core.fit(m)
    return lambda m: reference.fit(m.astype(float))


def _scores(cal: FitResult, s: synth.Synthetic) -> tuple[float, float, float]:
    t = s.truth
    err = metrics.heading_error(cal, s.mag, s.accel, s.heading_deg)
    turn = metrics.level_turn_error_deg(cal.a_inv, cal.b, t.a, t.b, INCLINATION_DEG, TURN_DEG)
    return err.rms_deg, err.worst_deg, turn


def run_trial(case: Case, seed: int, fit: Fit) -> Trial:
    s = synth.generate(case.options(seed))
    plain = fit(s.mag)
    if not plain.ok:
        return Trial(case.name, seed, None, None, None, refused=plain.status)
    scores = _scores(plain, s)
    try:
        alignment = align.estimate_for(plain, s.mag, s.accel)
    except align.AlignmentError as exc:
        return Trial(case.name, seed, *scores, refused=exc.reason)
    aligned = align.align_calibration(plain, alignment)
    error = align.rotation_angle_deg(alignment.rotation.T @ s.truth.misalignment)
    return Trial(case.name, seed, *scores, *_scores(aligned, s), alignment_error_deg=error)


def run_all(fit: Fit, cases: Sequence[Case] = CASES, seeds: Sequence[int] = SEEDS) -> list[Trial]:
    return [run_trial(case, seed, fit) for case in cases for seed in seeds]


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _worst(values: list[float]) -> float | None:
    return max(values) if values else None


def summarize(trials: Sequence[Trial]) -> list[dict[str, Any]]:
    """Per case, in order: median RMS, worst worst, worst turn error (plain, aligned)."""
    rows: list[dict[str, Any]] = []
    for name in dict.fromkeys(t.case for t in trials):
        group = [t for t in trials if t.case == name]

        def col(attr: str, group: list[Trial] = group) -> list[float]:
            return [v for t in group if (v := getattr(t, attr)) is not None]

        rows.append(
            {
                "case": name,
                "trials": len(group),
                "plain_rms_median_deg": _median(col("plain_rms_deg")),
                "plain_worst_deg": _worst(col("plain_worst_deg")),
                "plain_turn_worst_deg": _worst(col("plain_turn_deg")),
                "aligned_rms_median_deg": _median(col("aligned_rms_deg")),
                "aligned_worst_deg": _worst(col("aligned_worst_deg")),
                "aligned_turn_worst_deg": _worst(col("aligned_turn_deg")),
                "alignment_error_median_deg": _median(col("alignment_error_deg")),
                "refused": sum(t.refused is not None for t in group),
            }
        )
    return rows


COLUMNS = (
    ("case", "case", "{}"),
    ("plain_rms_median_deg", "plain RMS", "{:.2f}"),
    ("plain_worst_deg", "worst", "{:.2f}"),
    ("plain_turn_worst_deg", "turn90", "{:.2f}"),
    ("aligned_rms_median_deg", "aligned RMS", "{:.2f}"),
    ("aligned_worst_deg", "worst", "{:.2f}"),
    ("aligned_turn_worst_deg", "turn90", "{:.2f}"),
    ("alignment_error_median_deg", "R error", "{:.3f}"),
    ("refused", "refused", "{}"),
)


def table_lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The summary as a fixed-width text table ('-' where every trial was refused)."""
    cells = [[head for _, head, _ in COLUMNS]]
    for row in rows:
        cells.append(["-" if row[k] is None else fmt.format(row[k]) for k, _, fmt in COLUMNS])
    widths = [max(len(r[i]) for r in cells) for i in range(len(COLUMNS))]

    def line(r: list[str]) -> str:
        first = r[0].ljust(widths[0])
        return "  ".join([first, *(c.rjust(w) for c, w in zip(r[1:], widths[1:]))]).rstrip()

    out = [line(cells[0]), "  ".join("-" * w for w in widths)]
    return out + [line(r) for r in cells[1:]]


LEGEND = """\
Heading error in degrees, {seeds} seeds a case, {n} samples, dip {dip:g} degrees, engine {engine}.
plain = the fit's symmetric A_inv; aligned = R A_inv with R from the same recording's accelerometer.
RMS = median over seeds of the RMS heading error over the samples (body +x within 45 deg of level);
worst = worst over seeds and samples; turn90 = worst error of a 90-degree turn on a level table
over every start heading and seed (the tutorial's "90 reads as 80" is 10);
R error = median angle between estimated and true rotation;
refused = trials without an alignment (the AlignmentError of a level recording)."""


def report(rows: Sequence[dict[str, Any]], engine: str) -> list[str]:
    legend = LEGEND.format(seeds=len(SEEDS), n=N_SAMPLES, dip=INCLINATION_DEG, engine=engine)
    return [*legend.splitlines(), "", *table_lines(rows)]


def to_json(trials: Sequence[Trial], engine: str) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "engine": engine,
        "seeds": list(SEEDS),
        "cases": [asdict(c) | {"name": c.name} for c in CASES],
        "summary": summarize(trials),
        "trials": [asdict(t) for t in trials],
    }


def write_outputs(out_dir: Path, doc: dict[str, Any], lines: list[str]) -> None:
    (out_dir / "results.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    (out_dir / "RESULTS.md").write_text(
        "# Heading benchmark results\n\n"
        "Written by `make bench-heading` (bench/heading/run_heading.py); the method:"
        ' docs/MODELS.md, "Accelerometer alignment (host)".\n\n```text\n'
        + "\n".join(lines)
        + "\n```\n",
        encoding="utf-8",
    )


def default_engine() -> str:
    try:
        engine_fit("c")
    except CoreLibraryError:
        return "numpy"
    return "c"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="output folder (default: this one)")
    parser.add_argument("--engine", choices=("c", "numpy"), help="default: c when built")
    args = parser.parse_args(argv)
    if not args.out.is_dir():
        print(f"error: output folder {args.out} does not exist", file=sys.stderr)
        return 2
    engine = args.engine or default_engine()
    try:
        fit = engine_fit(engine)
    except CoreLibraryError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    trials = run_all(fit)
    doc = to_json(trials, engine)
    lines = report(doc["summary"], engine)
    write_outputs(args.out, doc, lines)
    print("\n".join(lines))
    print(f"\n{len(trials)} trials in {time.perf_counter() - start:.1f} s; wrote "
          f"{args.out / 'RESULTS.md'} and results.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
