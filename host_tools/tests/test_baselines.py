"""The accuracy benchmark's methods (ironfit.baselines), its suite and its scoring rules.

Every method must recover the truth of an easy recording, fail with a reason
(never raise, never return NaN) on data it cannot fit, and refuse malformed
input with a clear ValueError. The suite (bench/accuracy/suite.py) must give
the same samples for the same seed, and docs/ACCURACY.md must print it as it is.
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from ironfit import baselines, metrics, synth

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "bench" / "accuracy"
sys.path.insert(0, str(BENCH))  # the benchmark's modules import each other by name

import report  # noqa: E402
import run_accuracy  # noqa: E402
import scoring  # noqa: E402
import suite  # noqa: E402
import targets  # noqa: E402

NAMES = [m.name for m in baselines.METHODS]
FULL_MODEL = [n for n in NAMES if n != "minmax"]  # methods whose model holds any soft iron

# Easy case: whole sphere, 0.1% noise, 2,000 samples, hard iron (1500, -800, 300) counts.
# Worst-direction error (degrees) and |b - b_true| / field each method must reach:
# the ellipsoid fits reach about 0.01 deg; min/max is limited by how close the
# samples come to each axis' extremes (about 0.2 deg here).
TOLERANCE_DEG = {name: 0.05 for name in NAMES} | {"minmax": 0.5}
TOLERANCE_B = {name: 5e-4 for name in NAMES} | {"minmax": 5e-3}


def easy(seed: int, rotation: str, axes: tuple[float, float, float]) -> synth.Synthetic:
    return synth.generate(
        synth.SynthOptions(
            n=2000,
            seed=seed,
            noise=0.001,
            coverage="sphere",
            axes=axes,
            rotation=rotation,
            hard_iron=(1500.0, -800.0, 300.0),
        )
    )


@pytest.fixture
def method(request: pytest.FixtureRequest):
    """The method named by the test's parameter; the ironfit rows need the C core."""
    name = request.param
    if name.startswith("ironfit"):
        request.getfixturevalue("core_lib")
    return baselines.method(name)


def errors(out: baselines.Outcome, truth: synth.Truth) -> tuple[float, float]:
    assert isinstance(out, baselines.Calibration), f"failed: {out}"
    return (
        metrics.worst_direction_error_deg(out.a_inv, out.b, truth.a, truth.b),
        metrics.b_error_relative(out.b, truth.b, truth.field),
    )


# ---- every method on easy data ------------------------------------------------------


@pytest.mark.parametrize("method", NAMES, indirect=True)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_every_method_recovers_axis_aligned_truth(method: baselines.Method, seed: int):
    s = easy(seed, "none", (1.5, 1.2, 1.0))
    deg, b_rel = errors(method.fit(s.mag), s.truth)
    assert deg < TOLERANCE_DEG[method.name]
    assert b_rel < TOLERANCE_B[method.name]


@pytest.mark.parametrize("method", FULL_MODEL, indirect=True)
def test_full_models_recover_a_rotated_soft_iron(method: baselines.Method):
    # Off-diagonal soft iron: a wrong index in a 3x3 layout shows here, not above.
    s = easy(4, "random", (2.0, 1.4, 1.0))
    deg, b_rel = errors(method.fit(s.mag), s.truth)
    assert deg < 0.05
    assert b_rel < 5e-4


def test_minmax_cannot_see_a_rotated_soft_iron():
    # Its model is per-axis: a rotated 2:1 ellipsoid leaves degrees of error.
    s = easy(4, "random", (2.0, 1.4, 1.0))
    deg, _ = errors(baselines.minmax(s.mag), s.truth)
    assert deg > 5.0


def test_calibration_maps_samples_near_the_unit_sphere():
    # Every method returns h = A_inv (m - b) with |h| about 1, not just a direction.
    s = easy(1, "random", (1.5, 1.2, 1.0))
    for m in baselines.METHODS:
        if m.name.startswith("ironfit"):
            continue  # the core's own tests cover its scale
        out = m.fit(s.mag)
        assert isinstance(out, baselines.Calibration)
        radius = np.linalg.norm((s.mag - out.b) @ out.a_inv.T, axis=1)
        assert np.median(radius) == pytest.approx(1.0, abs=0.02), m.name


# ---- failures and bad input ------------------------------------------------------------


@pytest.mark.parametrize("method", NAMES, indirect=True)
@pytest.mark.parametrize(
    "samples",
    [
        np.tile([100, -200, 300], (50, 1)),  # a stuck sensor
        np.array([[100, 0, 0], [0, 100, 0], [0, 0, 100]]),  # three samples
        np.column_stack([np.arange(40), 2 * np.arange(40), 3 * np.arange(40)]),  # a line
    ],
    ids=["all-alike", "three", "line"],
)
def test_hopeless_data_fail_with_a_reason_or_stay_finite(method, samples):
    out = method.fit(samples)
    if isinstance(out, baselines.Failure):
        assert out.reason and out.reason.replace("_", "").isalpha()
    else:
        assert np.all(np.isfinite(out.a_inv)) and np.all(np.isfinite(out.b))


@pytest.mark.parametrize("method", NAMES, indirect=True)
def test_stuck_sensor_is_a_failure(method):
    assert not method.fit(np.tile([100, -200, 300], (50, 1))).ok


@pytest.mark.parametrize("method", NAMES, indirect=True)
@pytest.mark.parametrize(
    "samples, message",
    [
        (np.zeros((10, 2)), "n x 3"),
        (np.zeros(30), "n x 3"),
        (np.array([[1.0, 2.0, np.nan]] * 30), "finite"),
    ],
)
def test_malformed_samples_are_a_clear_value_error(method, samples, message):
    with pytest.raises(ValueError, match=message):
        method.fit(samples)


def test_ironfit_rows_take_what_the_board_takes(core_lib):
    with pytest.raises(ValueError, match="int16"):
        baselines.ironfit_core(np.full((30, 3), 40000), "full")
    rng = np.random.default_rng(5)
    too_many = rng.integers(-3000, 3000, (65536, 3))
    assert baselines.ironfit_core(too_many, "full") == baselines.Failure("overflow")


def test_ironfit_rows_refuse_an_implausible_field_as_the_record_does(core_lib):
    """The record's check 5 (docs/RECORD.md): 100 to 1,000 mgauss at +-2 gauss."""
    strong = synth.generate(synth.SynthOptions(n=1200, seed=3, field=14000.0))  # 1,120 mgauss
    assert baselines.ironfit_core(strong.mag, "auto") == baselines.Failure("field")
    earth = synth.generate(synth.SynthOptions(n=1200, seed=3, field=11000.0))  # 880 mgauss
    assert isinstance(baselines.ironfit_core(earth.mag, "auto"), baselines.Calibration)


def test_unknown_method_names_the_known_ones():
    with pytest.raises(ValueError, match="ml-lm"):
        baselines.method("nope")


def test_ardupilot_soft_iron_limits():
    ok = baselines._soft_iron_acceptable
    assert ok(np.array([1.0, 0.9, 1.2]), np.array([0.1, -0.2, 0.0]))
    assert not ok(np.array([0.1, 1.0, 1.0]), np.zeros(3))  # an axis shrunk away
    assert not ok(np.array([1.0, 6.0, 1.0]), np.zeros(3))
    assert not ok(np.ones(3), np.array([0.0, 1.5, 0.0]))


def test_methods_are_unique_and_described():
    assert len(set(NAMES)) == len(NAMES)
    assert {"ironfit-full", "ironfit-auto", "lg-tutorial", "eig10", "minmax", "ml-lm"} <= set(
        NAMES
    )
    assert all(m.summary for m in baselines.METHODS)


# ---- the metrics on the truth itself ---------------------------------------------------


@pytest.mark.parametrize("name", ["base", "ratio3:3:1", "hi20k"])
def test_the_truth_scores_zero(name):
    case = next(c for c in suite.cases() if c.name == name)
    t = case.generate(1).truth
    assert metrics.worst_direction_error_deg(t.a_inv_symmetric, t.b, t.a, t.b) < 1e-6
    assert metrics.worst_direction_error_deg(np.linalg.inv(t.a), t.b, t.a, t.b) < 1e-6
    assert metrics.b_error_relative(t.b, t.b, t.field) == 0.0
    truth = baselines.Calibration(t.a_inv_symmetric, t.b)
    oracle = baselines.Method("truth", lambda _: truth, "returns the truth")
    score = scoring.score_method(oracle, case.generate(1).mag, t)
    assert score.ok and score.worst_deg < 1e-6 and score.b_rel == 0.0


# ---- the suite -------------------------------------------------------------------------


def test_same_seed_same_samples_other_seed_other_samples():
    for case in suite.cases()[:6]:
        a, b = case.generate(3), case.generate(3)
        assert np.array_equal(a.mag, b.mag)
        assert np.array_equal(a.truth.a, b.truth.a) and np.array_equal(a.truth.b, b.truth.b)
        assert not np.array_equal(a.mag, case.generate(4).mag)


def test_the_suite_is_the_same_every_time():
    first, second = suite.cases(), suite.cases()
    assert first == second
    names = [c.name for c in first]
    assert len(set(names)) == len(names)
    assert names[0] == "base" and first[0].factors == suite.BASELINE


def test_every_level_is_varied_alone_from_the_baseline():
    for factor in suite.FACTORS:
        levels = [c.factors.level(factor) for c in suite.one_at_a_time(factor)]
        assert levels == list(suite.LEVELS[factor])


def test_every_case_is_valid_int16_with_the_field_of_the_brief():
    for case in suite.cases():
        options = case.options(1)
        options.check()
        assert options.field == 6000.0
        assert case.factors.hard_iron <= 20000.0
    s = next(c for c in suite.cases() if c.name == "ratio3+hi20k").generate(1)
    assert s.mag.dtype.kind == "i" and np.abs(s.mag).max() <= 32767


def test_a_bad_design_level_is_refused(monkeypatch):
    monkeypatch.setattr(suite, "DESIGN", ({"noise": 0.02},))
    with pytest.raises(ValueError, match="not a level of noise"):
        suite.cases()


def test_docs_print_the_suite_as_defined():
    text = (REPO / "docs" / "ACCURACY.md").read_text(encoding="utf-8")
    for row in suite.describe():
        cells = [c.strip() for c in row]
        line = "| " + " | ".join(cells) + " |"
        assert line in text, f"docs/ACCURACY.md lacks the suite row {line}"
    assert f"{len(suite.SEEDS)} seeds" in text


# ---- the scoring rules ----------------------------------------------------------------


def test_a_failure_counts_as_worse_than_any_number():
    ok, fail = scoring.Score(0.2, 0.01), scoring.Score(None, None, "coplanar")
    s = scoring.summarise([scoring.Score(0.1, 0.01), ok, fail])
    assert (s.median_deg, s.worst_deg, s.failures) == (0.2, None, 1)
    assert s.reasons == {"coplanar": 1}
    half = scoring.summarise([ok, fail])
    assert half.median_deg is None  # half the trials failed


def test_ranks_share_ties():
    assert list(scoring.ranks(np.array([0.3, 0.1, 0.1, np.inf, np.inf]))) == [
        3.0,
        1.5,
        1.5,
        4.5,
        4.5,
    ]


# ---- the report and its comparison with the previous run --------------------------------
CHEAP = [baselines.method("eig10"), baselines.method("minmax")]


@pytest.fixture(scope="module")
def small_run() -> dict:
    """Two cases, two seeds, two methods: a results.json document."""
    chosen = [c for c in suite.cases() if c.name in ("base", "yaw")]
    trials = [scoring.run_trial(c, seed, CHEAP) for c in chosen for seed in (1, 2)]
    return report.to_json(trials, [(m.name, m.summary) for m in CHEAP])


def test_report_shows_the_previous_figures_and_marks_moves(small_run):
    prev = copy.deepcopy(small_run)
    prev["cases"][0]["summary"]["eig10"]["median_deg"] = 10.0  # was much worse
    prev["ranking"]["minmax"]["median_deg"] = 1.0
    text = "\n".join(report.Report(small_run, prev).lines())
    assert "previous run: bench/accuracy/previous.json" in text
    base_row = next(line for line in text.splitlines() if line.lstrip().startswith("base "))
    assert base_row.split()[2].endswith("-")  # eig10's median cell: better than before
    assert "(1.00)" in text  # minmax's previous median in the ranking
    assert "  prev" in text  # a previous line under every one-factor row


def test_report_without_a_previous_run_says_so(small_run):
    text = "\n".join(report.Report(small_run, None).lines())
    assert "previous run: none" in text
    assert "yaw" in text and "fail" in text  # eig10 fails some level recordings
    json.loads(report.dumps(small_run))  # the file form is JSON


def test_a_broken_previous_run_is_ignored_not_fatal(small_run, tmp_path, capsys):
    path = tmp_path / "results.json"
    path.write_text("{not json", encoding="utf-8")
    assert run_accuracy.load_previous(path) is None
    assert "ignoring" in capsys.readouterr().err
    odd = {"format": report.FORMAT, "cases": [{"no": "name"}, 3], "ranking": {"eig10": 5}}
    assert report.Report(small_run, odd).lines()


def test_outputs_keep_the_previous_results(small_run, tmp_path):
    run_accuracy.write_outputs(tmp_path, small_run, ["first"])
    run_accuracy.write_outputs(tmp_path, small_run, ["second"])
    assert (tmp_path / "previous.json").read_text() == (tmp_path / "results.json").read_text()
    assert "second" in (tmp_path / "RESULTS.md").read_text()


# ---- the targets ---------------------------------------------------------------------------


def _case(coverage: str, reasons: tuple[str, ...] = ("coverage",), **medians: float | None) -> dict:
    """A case of a run with these medians (None: refused for `reasons`)."""
    summary = {
        m: {"median_deg": v, "reasons": {} if v is not None else {r: 10 for r in reasons}}
        for m, v in medians.items()
    }
    return {"name": "c", "factors": {"coverage": coverage}, "summary": summary}


def _met(case: dict) -> dict[str, bool]:
    return {f.target: f.ok for f in targets.check_case(case, "ironfit-als-auto")}


def test_targets_not_worse_within_the_tolerance_and_ml_by_coverage():
    ok = _case("sphere", **{"ironfit-als-auto": 0.12, "lg-tutorial": 0.12, "eig10": 0.115,
                            "ml-lm": 0.1})
    assert _met(ok) == {"vs lg-tutorial": True, "vs eig10": True, "vs ml-lm": True}
    worse = _case("sphere", **{"ironfit-als-auto": 0.13, "lg-tutorial": 0.2, "eig10": 0.12,
                               "ml-lm": 0.1})
    assert _met(worse) == {"vs lg-tutorial": True, "vs eig10": False, "vs ml-lm": False}
    hemi = _case("hemisphere", **{"ironfit-als-auto": 0.19, "lg-tutorial": 0.2, "eig10": 0.2,
                                  "ml-lm": 0.1})
    assert _met(hemi)["vs ml-lm"] is True  # 1.9x: within 2x off the whole sphere
    yaw = _case("yaw", **{"ironfit-als-auto": 19.0, "lg-tutorial": 70.0, "eig10": None,
                          "ml-lm": 179.0})
    assert _met(yaw) == {"vs lg-tutorial": True, "vs eig10": True}  # no ml target for yaw


def test_targets_a_coverage_refusal_counts_only_off_the_whole_sphere():
    band = _case("band", **{"ironfit-als-auto": None, "lg-tutorial": 5.3, "eig10": 1.1,
                            "ml-lm": None})
    assert all(_met(band).values())
    sphere = _case("sphere", **{"ironfit-als-auto": None, "lg-tutorial": 0.1, "eig10": 0.1,
                                "ml-lm": 0.1})
    assert not any(_met(sphere).values())


def test_targets_a_refusal_counts_only_where_no_method_does_well():
    """Below targets.GOOD_DEG (1 degree) some method does well: refusing is then a miss."""
    low_noise = _case("band", **{"ironfit-als-auto": None, "lg-tutorial": 0.3, "eig10": 0.25,
                                 "ml-lm": 0.5})
    assert not any(_met(low_noise).values())
    uncertain = _case("band", reasons=("uncertain",),
                      **{"ironfit-als-auto": None, "lg-tutorial": 5.3, "eig10": 1.1, "ml-lm": None})
    assert all(_met(uncertain).values())


def test_the_saved_run_prints_its_targets_and_the_mega_misses_only_the_documented_case():
    saved = json.loads((BENCH / "results.json").read_text(encoding="utf-8"))
    text = (BENCH / "RESULTS.md").read_text(encoding="utf-8")
    assert "\n".join(targets.lines(saved)) in text  # RESULTS.md is this run's
    mega = [f for f in targets.check_run(saved) if f.method == "ironfit-als-auto"]
    assert len(mega) == 3 * len(saved["cases"]) - 2  # no ml-lm target for the 2 yaw cases
    # docs/ACCURACY.md, "Targets": band+ratio3, where eig10 reaches 0.99 degrees
    assert {f.case for f in mega if not f.ok} == {"band+ratio3"}


# ---- the README's excerpt of the saved run --------------------------------------------------

README_CASES = {  # the README's row labels -> suite case names
    "whole sphere, 0.5 % noise": "base",
    "axis ratio 3": "ratio3",
    "3 % noise": "noise3%",
    "hemisphere": "hemi",
    "+-30 deg band": "band",
    "1 % outlier spikes": "out1%",
    "1 % spikes, hemisphere": "hemi+out1%",
    "1 % spikes, axis ratio 3": "ratio3+out1%",
}
README_METHODS = ("ironfit-auto", "ironfit-als-auto", "lg-tutorial", "eig10", "minmax", "ml-lm")


def test_the_readme_table_is_the_saved_run():
    """README.md's accuracy rows are medians of bench/accuracy/results.json, as printed."""
    saved = json.loads((BENCH / "results.json").read_text(encoding="utf-8"))
    cases = {c["name"]: c["summary"] for c in saved["cases"]}
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    rows = {}
    for line in readme.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] in README_CASES:
            rows[cells[0]] = cells[2:]
    assert set(rows) == set(README_CASES)
    for label, cells in rows.items():
        summary = cases[README_CASES[label]]
        want = [_readme_cell(summary[m]) for m in README_METHODS]
        assert cells == want, label


def _readme_cell(summary: dict) -> str:
    """A median as the tables print it; a row the board's coverage check refused says so."""
    if summary["median_deg"] is None and set(summary["reasons"]) <= targets.REFUSAL_REASONS:
        return f"refused ({', '.join(sorted(summary['reasons']))})"
    return report.fmt_deg(summary["median_deg"])
