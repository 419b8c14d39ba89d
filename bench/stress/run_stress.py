"""Stress run: the board's calibrations over a grid wider than the accuracy suite.

Run: .venv/bin/python bench/stress/run_stress.py   (make bench-stress; needs make core-lib)
     ... --seeds K      seeds 1..K per grid point (default 5)
     ... --out FILE     write the tables there too (default: RESULTS.md beside this file)

The accuracy suite (bench/accuracy) scores ten seeds of 40 chosen cases. This run
asks a different question: over every combination of coverage, noise, axis ratio,
sample count and spike rate, how often does a firmware *answer* (take a
calibration it would use) that is worse than 1 or 5 degrees? A refusal is safe (the
calibration in use stays); a wrong answer is not. The board's path is the suite's:
ironfit.baselines.ironfit_core (the engine's warm-up and outlier gate, the C core, the
board's refusals, docs/MODELS.md "When the board refuses", and the record's field check),
on the suite's generator
(bench/accuracy/suite.py: field 6,000 counts, dip 60 degrees, hard iron +-2,000). How
to read it: docs/ACCURACY.md, "Stress run".
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import sys
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "accuracy"))  # the suite's generator and scoring

from ironfit.baselines import Method, method  # noqa: E402
from scoring import Score, run_trial  # noqa: E402
from suite import BASELINE, Case  # noqa: E402

WORKERS = 2  # the machine's cores; trials are independent
ENGINES = ("ironfit-auto", "ironfit-als-auto")  # the Uno's default, the Mega's
LABELS = {"ironfit-auto": "Uno (ironfit-auto)", "ironfit-als-auto": "Mega (ironfit-als-auto)"}
COVERAGES = ("band", "hemisphere", "sphere")
NOISES = (0.001, 0.005, 0.01, 0.03)  # per-axis standard deviation / field
RATIOS = ("1.5", "3", "3:3:1")  # keys of suite.RATIOS
SAMPLES = (300, 1000, 5000, 20000)
SPIKES = (0.0, 0.003, 0.01, 0.03)  # fraction of samples with a spike of 1..3 x field
OFF_DEG = (1.0, 5.0)  # an answer worse than these is off; worse than 5, silently wrong
WORST_SHOWN = 5


@dataclass(frozen=True)
class Point:
    """One grid point and seed, and each engine's score there."""

    coverage: str
    noise: float
    ratio: str
    n: int
    spikes: float
    seed: int
    scores: dict[str, Score]

    def label(self) -> str:
        return (f"{self.coverage} noise {100 * self.noise:g}% ratio {self.ratio} n {self.n} "
                f"spikes {100 * self.spikes:g}% seed {self.seed}")


def grid(seeds: int) -> list[tuple[str, float, str, int, float, int]]:
    return list(itertools.product(COVERAGES, NOISES, RATIOS, SAMPLES, SPIKES,
                                  range(1, seeds + 1)))


def _engines() -> tuple[Method, ...]:
    return tuple(method(name) for name in ENGINES)


def run_point(job: tuple[str, float, str, int, float, int]) -> Point:
    coverage, noise, ratio, n, spikes, seed = job
    factors = replace(BASELINE, coverage=coverage, noise=noise, ratio=ratio, n=n,
                      outliers=spikes)
    trial = run_trial(Case("stress", factors, ()), seed, _engines())
    return Point(coverage, noise, ratio, n, spikes, seed, trial.scores)


def run_all(seeds: int, workers: int) -> list[Point]:
    jobs = grid(seeds)
    if workers <= 1:
        return [run_point(j) for j in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(run_point, jobs, chunksize=16))


def _answers(points: Iterable[Point], engine: str) -> list[float]:
    return [s.worst_deg for p in points if (s := p.scores[engine]).ok and s.worst_deg is not None]


def summary_row(title: str, points: Sequence[Point], engine: str) -> list[str]:
    """trials, answered, median of the answers, answers off by more than each OFF_DEG."""
    errs = _answers(points, engine)
    median = f"{statistics.median(errs):.3g}" if errs else "-"
    return [title, str(len(points)), str(len(errs)), median,
            *(str(sum(e > off for e in errs)) for off in OFF_DEG)]


def table(title: str, header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" if i == 0 else f"{{:>{w}}}" for i, w in enumerate(widths))
    return [title, "  " + fmt.format(*header), "  " + fmt.format(*("-" * w for w in widths)),
            *("  " + fmt.format(*r) for r in rows), ""]


def report(points: Sequence[Point], seeds: int) -> list[str]:
    header = ["", "trials", "answered", "median deg", *(f"> {off:g} deg" for off in OFF_DEG)]
    lines = [f"ironfit stress run: {len(points)} trials ({seeds} seeds of "
             f"{len(points) // seeds} grid points); a refusal keeps the "
             "calibration in use, an answer is used", ""]
    for engine in ENGINES:
        by_spikes = [summary_row(f"spikes {100 * s:g}%", [p for p in points if p.spikes == s],
                                 engine) for s in SPIKES]
        clean = [p for p in points if p.spikes == 0.0]
        by_cov = [summary_row(f"{c}, no spikes", [p for p in clean if p.coverage == c], engine)
                  for c in COVERAGES]
        lines += table(f"{LABELS[engine]}: answers and how far off (worst direction, degrees)",
                       header, [*by_spikes, *by_cov])
        worst = sorted((p for p in points if p.scores[engine].ok),
                       key=lambda p: -p.scores[engine].sort_key())[:WORST_SHOWN]
        lines += [f"  worst answers of {engine}:"]
        lines += [f"    {p.scores[engine].worst_deg:7.2f} deg  {p.label()}" for p in worst]
        lines += [""]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds per grid point (default 5)")
    parser.add_argument("--out", type=Path, default=HERE / "RESULTS.md",
                        help="Markdown file for the tables (default bench/stress/RESULTS.md)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error("--seeds must be at least 1")
    start = time.monotonic()
    points = run_all(args.seeds, WORKERS)
    lines = report(points, args.seeds)
    print("\n".join(lines))
    print(f"({time.monotonic() - start:.0f} s)")
    args.out.write_text("# Stress run results\n\nWritten by `make bench-stress` "
                        "(bench/stress/run_stress.py); how to read it: docs/ACCURACY.md, "
                        "\"Stress run\".\n\n```text\n" + "\n".join(lines) + "```\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
