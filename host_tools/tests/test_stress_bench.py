"""The stress run (bench/stress/run_stress.py, docs/ACCURACY.md "Stress run"): its grid,
its counts of answers off by more than 1 and 5 degrees, one grid point through both
firmwares' board path, and the committed RESULTS.md being a whole run."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
STRESS = REPO / "bench" / "stress"
sys.path.insert(0, str(STRESS))

import run_stress  # noqa: E402
from scoring import Score  # noqa: E402  (run_stress put bench/accuracy on the path)


def point(spikes: float, *errors: float | None) -> run_stress.Point:
    """A grid point whose two engines scored `errors` (None: refused)."""
    scores = {
        name: Score(err, 0.0) if err is not None else Score(None, None, "coverage")
        for name, err in zip(run_stress.ENGINES, errors, strict=True)
    }
    return run_stress.Point("band", 0.005, "1.5", 1000, spikes, 1, scores)


def test_the_grid_is_every_combination_of_its_levels():
    jobs = run_stress.grid(2)
    assert len(jobs) == 3 * 4 * 3 * 4 * 4 * 2
    assert len(set(jobs)) == len(jobs)
    assert {j[4] for j in jobs} == set(run_stress.SPIKES)


def test_a_row_counts_answers_and_how_far_off_they_are():
    uno, _ = run_stress.ENGINES
    points = [point(0.0, 0.5, 0.1), point(0.0, 2.0, None), point(0.0, 7.0, None),
              point(0.0, None, None)]
    # trials, answered, median of the answers, answers > 1 deg, answers > 5 deg
    assert run_stress.summary_row("x", points, uno) == ["x", "4", "3", "2", "2", "1"]
    assert run_stress.summary_row("y", points, run_stress.ENGINES[1]) == [
        "y", "4", "1", "0.1", "0", "0"]
    assert run_stress.summary_row("z", [point(0.0, None, None)], uno)[3] == "-"


def test_the_report_has_both_firmwares_and_their_worst_answer():
    points = [point(s, 9.5 if s == 0.01 else 0.2, 0.3) for s in run_stress.SPIKES]
    text = "\n".join(run_stress.report(points, 1))
    assert "Uno (ironfit-auto)" in text and "Mega (ironfit-als-auto)" in text
    assert "9.50 deg  band noise 0.5% ratio 1.5 n 1000 spikes 1% seed 1" in text


def test_bad_seeds_are_refused_with_a_message(capsys):
    with pytest.raises(SystemExit):
        run_stress.main(["--seeds", "0"])
    assert "--seeds must be at least 1" in capsys.readouterr().err


def test_a_clean_sphere_is_answered_well_by_both_firmwares(core_lib):
    p = run_stress.run_point(("sphere", 0.005, "1.5", 1000, 0.0, 1))
    for name in run_stress.ENGINES:
        score = p.scores[name]
        assert score.ok and score.worst_deg is not None and score.worst_deg < 0.3, (name, score)


def test_a_band_is_refused_by_the_uno(core_lib):
    """The Uno never takes partial coverage (docs/MODELS.md, "When the board refuses")."""
    p = run_stress.run_point(("band", 0.005, "1.5", 1000, 0.0, 1))
    assert p.scores["ironfit-auto"].reason == "coverage"


def test_the_committed_results_are_a_whole_run():
    text = (STRESS / "RESULTS.md").read_text(encoding="utf-8")
    assert "2880 trials (5 seeds of 576 grid points)" in text
    for label in run_stress.LABELS.values():
        assert label in text
