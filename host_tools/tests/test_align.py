"""Accelerometer alignment (ironfit.align), the heading metrics, synth's misalignment option
and the heading benchmark (bench/heading)."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ironfit import align, csvio, frames, metrics, reference, synth
from ironfit.errors import CoreLibraryError
from ironfit.result import FitResult

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "bench" / "heading"))

import run_heading  # noqa: E402

# Tolerance on the recovered rotation, degrees. On sphere recordings of 1,000
# samples at 0.5% noise the estimate's standard error is 0.0175 deg per axis
# (Alignment.sigma_deg); the 3-D angle error is then chi(3)-distributed with
# median 1.54 sigma = 0.027 deg (measured over seeds 1..40: median 0.028, worst
# 0.055). 0.1 deg is 5.7 sigma: a correct estimator passes (p ~ 1e-6), one off
# by a tenth of the 5-degree misalignment fails.
ROTATION_TOL_DEG = 0.1


def recording(**changes: object) -> synth.Synthetic:
    opts = synth.SynthOptions(n=1000, seed=3, noise=0.005)
    return synth.generate(replace(opts, **changes))


def truth_calibration(s: synth.Synthetic) -> FitResult:
    """The best a magnetometer-only fit can do: the truth's symmetric A_inv."""
    t = s.truth
    return FitResult(
        status="ok", model="full", engine="truth", n=len(s.mag), a_inv=t.a_inv_symmetric, b=t.b,
        field=t.field,
    )


def exact_vectors(rotation: np.ndarray, n: int = 200, dip_deg: float = 60.0) -> tuple:
    """Noise-free (h_calibrated, g) of n random orientations with h_body = rotation h_cal."""
    rot = frames.random_rotations(np.random.default_rng(5), n)
    world_to_body = np.transpose(rot, (0, 2, 1))
    h_body = world_to_body @ frames.field_direction(dip_deg)
    return h_body @ rotation, world_to_body @ frames.UP  # rows: rotation^T h_body


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_known_misalignment_is_recovered(seed):
    s = recording(seed=seed, misalignment_deg=5.0)
    fit = reference.fit(s.mag.astype(float))
    a = align.estimate_for(fit, s.mag, s.accel)
    q = s.truth.misalignment
    assert align.rotation_angle_deg(q) == pytest.approx(5.0)
    assert align.rotation_angle_deg(a.rotation.T @ q) < ROTATION_TOL_DEG
    assert a.dip_deg == pytest.approx(60.0, abs=0.05)  # the synth's inclination
    assert a.sigma_deg < 0.05 and a.lever > 0.25  # whole sphere: well determined


def test_zero_misalignment_gives_near_identity():
    s = recording()
    a = align.estimate_for(truth_calibration(s), s.mag, s.accel)
    assert a.angle_deg < ROTATION_TOL_DEG


def test_large_rotation_exactly_from_noise_free_vectors():
    # 150 degrees: Gauss-Newton from identity alone would not get there; the TLS start does.
    q = frames.axis_angle(np.array([[1.0, 2.0, 3.0]]), np.radians([150.0]))[0]
    h, g = exact_vectors(q)
    a = align.estimate_alignment(h, g)
    assert np.allclose(a.rotation, q, atol=1e-9)
    assert a.dip_deg == pytest.approx(60.0, abs=1e-9)
    assert a.residual_deg < 1e-9


@pytest.mark.parametrize("dip_deg", [0.0, -40.0])
def test_equator_and_south(dip_deg):
    # g . R h = -sin(dip) = 0 at the equator: the estimate must not divide by it.
    q = frames.axis_angle(np.array([[0.0, 1.0, 1.0]]), np.radians([7.0]))[0]
    h, g = exact_vectors(q, dip_deg=dip_deg)
    a = align.estimate_alignment(h * 5000.0, g * 16384.0)  # counts: only directions matter
    assert np.allclose(a.rotation, q, atol=1e-9)
    assert a.dip_deg == pytest.approx(dip_deg, abs=1e-9)


def test_level_yaw_only_recording_is_refused():
    s = recording(coverage="yaw", misalignment_deg=5.0)
    with pytest.raises(align.AlignmentError, match="rotation about gravity") as info:
        align.estimate_for(truth_calibration(s), s.mag, s.accel)
    assert info.value.reason == "unobservable"


def test_field_along_gravity_is_refused():
    # At the magnetic pole the angle between field and gravity is 0 at every
    # orientation whatever R is: nothing to see.
    h, g = exact_vectors(np.eye(3), dip_deg=90.0)
    with pytest.raises(align.AlignmentError) as info:
        align.estimate_alignment(h, g)
    assert info.value.reason == "unobservable"


def test_too_few_and_bad_input():
    h, g = exact_vectors(np.eye(3), n=align.MIN_SAMPLES - 1)
    with pytest.raises(align.AlignmentError, match="at least 12") as info:
        align.estimate_alignment(h, g)
    assert info.value.reason == "too_few"
    h, g = exact_vectors(np.eye(3))
    for bad_h, bad_g in ((h[:, :2], g), (h, g[:-1]), (np.vstack([h[:-1], [0, 0, 0]]), g)):
        with pytest.raises(align.AlignmentError) as info:
            align.estimate_alignment(bad_h, bad_g)
        assert info.value.reason == "bad_input"


def test_aligned_calibration_is_r_a_inv_and_keeps_lengths():
    s = recording(misalignment_deg=5.0)
    fit = reference.fit(s.mag.astype(float))
    a = align.estimate_for(fit, s.mag, s.accel)
    aligned = align.align_calibration(fit, a)
    assert np.allclose(aligned.a_inv, a.rotation @ fit.a_inv)
    assert not np.allclose(aligned.a_inv, aligned.a_inv.T)  # no longer symmetric
    assert np.allclose(aligned.b, fit.b) and aligned.field == fit.field
    lengths = [np.linalg.norm(c.calibrate(s.mag), axis=1) for c in (aligned, fit)]
    assert np.allclose(*lengths)
    with pytest.raises(ValueError):
        align.align_calibration(FitResult(status="too_few", model="full", engine="numpy", n=3), a)


def test_alignment_fixes_heading():
    s = recording(misalignment_deg=5.0, misalignment_axis=(1.0, 0.0, 0.0))
    t = s.truth
    fit = reference.fit(s.mag.astype(float))
    aligned = align.align_calibration(fit, align.estimate_for(fit, s.mag, s.accel))
    plain_err = metrics.heading_error(fit, s.mag, s.accel, s.heading_deg)
    aligned_err = metrics.heading_error(aligned, s.mag, s.accel, s.heading_deg)
    # A 5-degree roll of the chip at a dip of 60 degrees: about 5 x tan(60) = 8.7 deg of
    # heading error at worst on a level board; the noise alone leaves about 0.65 deg RMS.
    assert plain_err.rms_deg > 4.0 and aligned_err.rms_deg < 1.0
    plain_turn = metrics.level_turn_error_deg(fit.a_inv, fit.b, t.a, t.b, 60.0)
    aligned_turn = metrics.level_turn_error_deg(aligned.a_inv, aligned.b, t.a, t.b, 60.0)
    assert plain_turn > 10.0 and aligned_turn < 0.5


def test_level_turn_error():
    s = recording(noise=0.0, misalignment_deg=5.0, misalignment_axis=(0.0, 0.0, 1.0))
    t = s.truth
    exact = np.linalg.inv(t.a)
    assert metrics.level_turn_error_deg(exact, t.b, t.a, t.b, 60.0) < 1e-9
    # A rotation about the board's z axis only offsets a level heading: turns stay right ...
    assert metrics.level_turn_error_deg(t.a_inv_symmetric, t.b, t.a, t.b, 60.0) < 1e-9
    # ... but every level heading is 5 degrees off (tilted, the error varies).
    level = recording(
        noise=0.0, accel_noise=0.0, coverage="yaw", misalignment_deg=5.0,
        misalignment_axis=(0.0, 0.0, 1.0),
    )
    err = metrics.heading_error(truth_calibration(level), level.mag, level.accel, level.heading_deg)
    # 0.5-count rounding of a 3,000-count horizontal field: 0.01 degrees.
    assert err.rms_deg == pytest.approx(5.0, abs=0.02)
    assert err.worst_deg == pytest.approx(5.0, abs=0.02)


def test_heading_difference_wraps():
    got = metrics.heading_difference_deg(np.array([1.0, 359.0, 180.0]), np.array([359.0, 1.0, 0.0]))
    assert got.tolist() == [2.0, -2.0, -180.0]


def test_synth_misalignment_zero_is_the_recording_before(tmp_path):
    # data/synth-sphere-2000.csv was written before the option existed (data/README.md).
    table = csvio.read_table(REPO / "data" / "synth-sphere-2000.csv")
    s = synth.generate(synth.SynthOptions(seed=7, max_ratio=1.4, misalignment_deg=0.0))
    assert np.array_equal(np.asarray(table.values)[:, :6], np.hstack([s.mag, s.accel]))
    assert np.array_equal(s.truth.misalignment, np.eye(3))
    assert np.array_equal(s.truth.a, s.truth.field * s.truth.soft_iron)


def test_synth_misalignment_changes_only_the_magnetometer():
    plain = recording(noise=0.0)  # noise-free, so that h below is the true direction
    turned = recording(noise=0.0, misalignment_deg=5.0, misalignment_axis=(0.0, 1.0, 1.0))
    q = turned.truth.misalignment
    assert np.allclose(q @ q.T, np.eye(3)) and np.linalg.det(q) == pytest.approx(1.0)
    assert np.allclose(q @ [0.0, 1.0, 1.0], [0.0, 1.0, 1.0])  # about the axis given
    assert align.rotation_angle_deg(q) == pytest.approx(5.0)
    assert np.allclose(turned.truth.a, turned.truth.field * turned.truth.soft_iron @ q.T)
    # Every other draw is the same: orientations, accelerometer, hard iron (and noise).
    assert np.array_equal(plain.accel, turned.accel)
    assert np.array_equal(plain.heading_deg, turned.heading_deg)
    assert np.array_equal(plain.truth.b, turned.truth.b)
    # m_turned - m_plain = field W (Q^T - I) h, up to the two roundings (< 1 count;
    # h from the rounded plain samples is off by 0.5 / 6000, a further 0.1 count at most).
    h = np.linalg.solve(plain.truth.a, (plain.mag - plain.truth.b).T).T
    predicted = h @ (turned.truth.a - plain.truth.a).T
    assert np.max(np.abs(predicted)) > 100.0  # the test sees a 5-degree turn
    assert np.max(np.abs(turned.mag - plain.mag - predicted)) < 1.1
    assert turned.truth.to_json()["misalignment"] == q.tolist()


def test_synth_rejects_a_zero_axis():
    with pytest.raises(ValueError, match="misalignment_axis"):
        synth.generate(synth.SynthOptions(misalignment_deg=1.0, misalignment_axis=(0.0, 0.0, 0.0)))


def test_heading_bench_saved_table_matches_a_fresh_run():
    saved = json.loads((REPO / "bench" / "heading" / "results.json").read_text())
    assert saved["format"] == run_heading.FORMAT
    try:
        fit = run_heading.engine_fit(saved["engine"])
    except CoreLibraryError:
        pytest.skip("the saved run used the C core, which is not built")
    case = run_heading.Case("sphere", 0.005, 5.0)
    fresh = [run_heading.run_trial(case, seed, fit) for seed in (1, 2)]
    saved_trials = [t for t in saved["trials"] if t["case"] == case.name and t["seed"] in (1, 2)]
    assert len(saved_trials) == 2
    for got, want in zip(fresh, saved_trials):
        for key, value in want.items():
            if isinstance(value, float):
                assert getattr(got, key) == pytest.approx(value, rel=1e-6), key
            else:
                assert getattr(got, key) == value, key
    # The summary and the printed table come from the trials the same way.
    assert saved["summary"] == run_heading.summarize(
        [run_heading.Trial(**t) for t in saved["trials"]]
    )
    text = (REPO / "bench" / "heading" / "RESULTS.md").read_text()
    for line in run_heading.table_lines(saved["summary"]):
        assert line in text


def test_heading_bench_small_run_shows_the_improvement():
    cases = [run_heading.Case("sphere", 0.005, 10.0), run_heading.Case("yaw", 0.005, 5.0)]
    trials = run_heading.run_all(run_heading.engine_fit("numpy"), cases, seeds=(1, 2))
    rows = run_heading.summarize(trials)
    sphere, yaw = rows
    assert sphere["trials"] == 2 and sphere["refused"] == 0
    assert sphere["plain_rms_median_deg"] > 10.0 > 1.0 > sphere["aligned_rms_median_deg"]
    assert sphere["alignment_error_median_deg"] < ROTATION_TOL_DEG
    assert yaw["refused"] == 2 and yaw["aligned_rms_median_deg"] is None
    assert any("-" in line for line in run_heading.table_lines(rows)[2:])


# ---- ironfit fit --align ---------------------------------------------------------------


def test_cli_fit_align_finds_the_chips_rotation(cli, tmp_path):
    synth_run = cli("synth", "m.csv", "-n", "1000", "--misalignment", "5",
                    "--misalignment-axis", "1,0,0")
    assert synth_run.code == 0
    truth = json.loads((tmp_path / "m.truth.json").read_text())
    run = cli("fit", "m.csv", "--align", "--json")
    assert run.code == 0
    obj = run.json()
    got = obj["alignment"]
    assert got["status"] == "ok"
    r, q = np.array(got["R"]), np.array(truth["misalignment"])
    assert align.rotation_angle_deg(r.T @ q) < ROTATION_TOL_DEG
    assert np.allclose(got["A_inv_aligned"], r @ np.array(obj["A_inv"]))
    assert got["dip_deg"] == pytest.approx(60.0, abs=0.05)
    text = cli("fit", "m.csv", "--align").out
    assert "align: R turns 4.9" in text or "align: R turns 5.0" in text


def test_cli_fit_align_refuses_a_level_recording(cli):
    assert cli("synth", "y.csv", "--coverage", "yaw").code == 0
    run = cli("fit", "y.csv", "--align", "--json")
    assert run.code == 1  # the fit is fine, the alignment is not possible
    obj = run.json()
    assert obj["status"] == "ok" and obj["alignment"]["status"] == "unobservable"
    assert "rotation about gravity" in run.err


def test_cli_fit_align_needs_accelerometer_columns(cli, tmp_path):
    rows = synth.generate(synth.SynthOptions(n=100)).mag
    (tmp_path / "mag.csv").write_text(
        "mx,my,mz\n" + "\n".join(",".join(str(v) for v in row) for row in rows) + "\n"
    )
    run = cli("fit", "mag.csv", "--align")
    assert run.code == 2 and "--accel-columns" in run.err
    assert cli("fit", "mag.csv", "--align", "--accel-columns", "0,1,7").code == 2


def test_cli_fit_align_on_the_seed_recording(cli, seed_path):
    # 9 columns: gyro, accel, mag; the accelerometer is columns 3,4,5 by default.
    default = cli("fit", seed_path, "--align", "--json").json()["alignment"]
    named = cli("fit", seed_path, "--align", "--accel-columns", "3,4,5", "--json").json()
    assert default["status"] == "ok" and named["alignment"]["R"] == default["R"]


# ---- the docs quote the saved run --------------------------------------------------------


def _saved_summary() -> dict[str, dict]:
    saved = json.loads((REPO / "bench" / "heading" / "results.json").read_text())
    return {row["case"]: row for row in saved["summary"]}


def _table_rows(text: str, heading: str) -> list[list[str]]:
    """The cells of the first Markdown table after `heading`, header and rule left out."""
    after = text.split(heading, 1)[1].splitlines()
    rows = [line for line in after if line.startswith("|")]
    start = after.index(rows[0])
    block = []
    for line in after[start:]:
        if not line.startswith("|"):
            break
        block.append([c.strip() for c in line.strip("|").split("|")])
    return block[2:]


def _cell(value: float | None, digits: int) -> str:
    return "refused" if value is None else f"{value:.{digits}f}"


def test_readme_heading_table_is_the_saved_run():
    rows = _table_rows((REPO / "README.md").read_text(), "### Heading with the accelerometer")
    summary = _saved_summary()
    names = [f"sphere noise 0.5% mis {m} deg" for m in (0, 2, 5, 10)]
    assert rows[0] == ["plain fit", *(_cell(summary[n]["plain_rms_median_deg"], 2) for n in names)]
    assert rows[1][1:] == [_cell(summary[n]["aligned_rms_median_deg"], 2) for n in names]


def test_models_heading_table_is_the_saved_run():
    text = (REPO / "docs" / "MODELS.md").read_text()
    rows = _table_rows(text.split("## Accelerometer alignment (host)", 1)[1], "**Measured.**")
    summary = _saved_summary()
    keys = ("plain_rms_median_deg", "plain_turn_worst_deg", "aligned_rms_median_deg",
            "aligned_turn_worst_deg")
    assert len(rows) >= 5
    for label, *cells in rows:
        coverage, noise, mis = (p.strip() for p in label.split(","))
        coverage = "yaw" if coverage == "level yaw-only" else coverage
        name = f"{coverage} noise {noise.replace(' % noise', '%')} mis {mis}"
        row = summary[name]
        want = [_cell(row[k], 2) for k in keys]
        err = row["alignment_error_median_deg"]
        want.append("-" if err is None else f"{err:.3f}")
        assert cells == want, name


def test_heading_figure_data():
    import figure  # bench/heading/figure.py (its drawing needs matplotlib; its data do not)

    s = synth.generate(figure.CASE.options(figure.SEED))
    plain = reference.fit(s.mag.astype(float))
    aligned = align.align_calibration(plain, align.estimate_for(plain, s.mag, s.accel))
    _, plain_err = figure.level_errors_deg(plain, s.truth.a, s.truth.b)
    _, aligned_err = figure.level_errors_deg(aligned, s.truth.a, s.truth.b)
    assert np.max(np.abs(plain_err)) > 5.0 and np.max(np.abs(aligned_err)) < 0.5
    heading, err = figure.sample_errors_deg(aligned, s.mag, s.accel, s.heading_deg)
    assert len(heading) == metrics.heading_error(aligned, s.mag, s.accel, s.heading_deg).samples
    assert np.sqrt(np.mean(err**2)) < 1.0
