"""The NumPy reference: published solution, truth recovery, branches, error codes, auto."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ironfit import csvio, frames, metrics, reference, synth, tutorial
from ironfit.status import Status

SEED_SCALE = 0.080  # mgauss per count, as the tutorial scaled the seed recording
MODELS_MD = Path(__file__).resolve().parents[2] / "docs" / "MODELS.md"

# The tutorial's published Li-Griffiths solution for the seed recording (its comments).
PUBLISHED_A_INV = np.array(
    [
        [2.06423128e-03, -1.04778851e-04, -1.09416190e-06],
        [-1.04778851e-04, 1.91693168e-03, 1.79409312e-05],
        [-1.09416190e-06, 1.79409312e-05, 1.99819154e-03],
    ]
)
PUBLISHED_B = np.array([80.51340236, 37.08931099, 105.6731885])


def seed_samples(path: Path) -> np.ndarray:
    return csvio.read_samples(path, "6,7,8", SEED_SCALE).values


def relative_a(a_inv: np.ndarray, expected: np.ndarray) -> float:
    return float(np.linalg.norm(a_inv - expected) / np.linalg.norm(expected))


def relative_b(b: np.ndarray, expected: np.ndarray, a_inv: np.ndarray) -> float:
    field = 1.0 / np.cbrt(np.linalg.det(a_inv))
    return float(np.linalg.norm(b - expected) / field)


# ---- the tutorial's published solution ----------------------------------------------


def test_tutorial_algorithm_reproduces_the_published_solution(seed_path):
    a_inv, b = tutorial.calibrate(seed_samples(seed_path))
    # The published numbers carry 9 significant digits.
    assert np.allclose(a_inv, PUBLISHED_A_INV, rtol=1e-7, atol=0)
    assert np.allclose(b, PUBLISHED_B, rtol=1e-8, atol=0)


def test_full_reference_reproduces_the_published_solution(seed_path):
    result = reference.fit(seed_samples(seed_path), "full")
    assert result.ok and result.branch == "lg"
    # Same estimator up to centring (exact) and the ridge (about 1e-7 relative).
    assert relative_a(result.a_inv, PUBLISHED_A_INV) < 1e-6
    assert relative_b(result.b, PUBLISHED_B, PUBLISHED_A_INV) < 1e-6
    assert result.n == 3000
    assert 0.0 < result.coverage < 0.75  # the seed recording misses much of the sphere


# ---- truth recovery ---------------------------------------------------------------------


def recover(opts: synth.SynthOptions, model: str) -> tuple[synth.Synthetic, object]:
    s = synth.generate(opts)
    return s, reference.fit(s.mag, model)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_full_recovers_a_rotated_soft_iron(seed):
    s, r = recover(
        synth.SynthOptions(
            n=2000, seed=seed, max_ratio=3.0, noise=0.005, max_hard_iron=20000, field=4000
        ),
        "full",
    )
    t = s.truth
    assert r.ok and r.model == "full"
    assert metrics.b_error_relative(r.b, t.b, t.field) < 2e-3
    assert relative_a(r.a_inv, t.a_inv_symmetric) < 5e-3
    assert abs(r.field / t.radius - 1) < 2e-3
    assert metrics.worst_direction_error_deg(r.a_inv, r.b, t.a, t.b) < 0.3
    assert r.residual_rms == pytest.approx(0.005, rel=0.2)  # about the noise
    assert r.coverage == 1.0


def test_sphere_recovers_offset_and_radius():
    s, r = recover(synth.SynthOptions(n=500, axes=(1, 1, 1), noise=0.002, field=5000), "sphere")
    assert r.ok and r.model == "sphere"
    assert metrics.b_error_relative(r.b, s.truth.b, 5000) < 1e-3
    assert r.field == pytest.approx(5000, rel=1e-3)
    assert np.allclose(r.a_inv, np.eye(3) / r.field)


def test_axis_recovers_axis_aligned_soft_iron():
    opts = synth.SynthOptions(n=1000, axes=(1.6, 1.0, 0.7), rotation="none", noise=0.002)
    s, r = recover(opts, "axis")
    assert r.ok and r.model == "axis"
    assert np.count_nonzero(r.a_inv - np.diag(np.diag(r.a_inv))) == 0
    assert relative_a(r.a_inv, s.truth.a_inv_symmetric) < 2e-3
    assert metrics.b_error_relative(r.b, s.truth.b, s.truth.field) < 1e-3


def test_planar_recovers_the_heading_of_a_level_board():
    # Soft iron about z only, so the x-y ellipse is the horizontal field's.
    w = [1.3, 0.2, 0.0, 0.2, 0.8, 0.0, 0.0, 0.0, 1.0]
    opts = synth.SynthOptions(
        n=400, coverage="yaw", soft_iron=tuple(w), noise=0.003, accel_noise=0.0, max_hard_iron=5000
    )
    s, r = recover(opts, "planar")
    assert r.ok and r.model == "planar"
    assert r.b[2] == 0.0  # a yaw-only board cannot observe the z offset
    assert np.allclose(r.b[:2], s.truth.b[:2], atol=0.002 * s.truth.field)
    assert r.a_inv[2, 2] == pytest.approx(1 / r.field)
    # The same orientations without noise: what remains is the calibration's error.
    clean = synth.generate(replace(opts, noise=0.0))
    heading = frames.tilt_compensated_heading(r.calibrate(clean.mag), clean.accel.astype(float))
    error = (heading - clean.heading_deg + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(error)) < 0.3
    assert r.coverage == 1.0  # all 12 sectors


# ---- flattened ellipsoids: the Frobenius branch ---------------------------------------


@pytest.mark.parametrize("model", ["axis", "full"])
def test_flattened_ellipsoid_takes_the_frobenius_branch(model):
    opts = synth.SynthOptions(n=2000, axes=(3, 3, 1), rotation="none", noise=0.002, field=3000)
    s, r = recover(opts, model)
    assert r.ok and r.branch == "frobenius"
    assert metrics.worst_direction_error_deg(r.a_inv, r.b, s.truth.a, s.truth.b) < 0.3
    # The tutorial's k = 4 fit, on the same data, is far off without saying so.
    a_inv, b = tutorial.calibrate(s.mag.astype(float))
    assert metrics.worst_direction_error_deg(a_inv, b, s.truth.a, s.truth.b) > 5.0


def test_round_ellipsoid_keeps_the_li_griffiths_branch():
    _, r = recover(synth.SynthOptions(n=1000, axes=(1, 1, 3), rotation="none"), "full")
    assert r.ok and r.branch == "lg"


# ---- error codes -------------------------------------------------------------------------


def documented_minimums() -> dict[str, int]:
    text = MODELS_MD.read_text(encoding="utf-8")
    found = re.search(r"sphere (\d+), axis (\d+), full (\d+), planar (\d+)", text)
    assert found, "minimum sample counts not found in docs/MODELS.md"
    return dict(zip(("sphere", "axis", "full", "planar"), map(int, found.groups())))


def sphere_points(n: int, seed: int = 0) -> np.ndarray:
    return synth.generate(synth.SynthOptions(n=n, seed=seed, axes=(1, 1, 1), noise=0.0)).mag


def assert_failed(result, status: Status) -> None:
    assert result.status == status.wire_name
    assert result.message == status.message
    numbers = [*result.a_inv.ravel(), *result.b, result.field, result.residual_rms, result.coverage]
    assert numbers == [0.0] * len(numbers)


@pytest.mark.parametrize("model", ["sphere", "axis", "full", "planar"])
def test_too_few_at_the_documented_minimum(model):
    need = documented_minimums()[model]
    assert reference.MIN_SAMPLES[model] == need
    data = synth.generate(
        synth.SynthOptions(n=need, coverage="yaw" if model == "planar" else "sphere")
    ).mag
    assert_failed(reference.fit(data[: need - 1], model), Status.TOO_FEW)
    assert reference.fit(data, model).ok


@pytest.mark.parametrize("model", ["auto", "sphere", "axis", "full", "planar"])
def test_all_alike(model):
    assert_failed(reference.fit(np.tile([100.0, -20.0, 3.0], (40, 1)), model), Status.ALL_ALIKE)


@pytest.mark.parametrize("model", ["auto", "sphere", "full", "planar"])
def test_collinear(model):
    t = np.linspace(-1, 1, 50)[:, None]
    line = np.array([100.0, 50.0, -20.0]) + t * np.array([3000.0, -1000.0, 200.0])
    assert_failed(reference.fit(line, model), Status.COLLINEAR)


@pytest.mark.parametrize("model", ["sphere", "axis", "full"])
def test_coplanar_for_3d_models(model):
    flat = synth.generate(synth.SynthOptions(n=200, coverage="yaw", accel_noise=0, noise=0)).mag
    assert_failed(reference.fit(flat, model), Status.COPLANAR)


@pytest.mark.parametrize("model", ["axis", "full"])
def test_not_ellipsoid_for_a_needle(model):
    # Axis ratio 25 > 20: not a magnetometer ellipsoid.
    opts = synth.SynthOptions(n=2000, axes=(25, 1, 1), rotation="none", noise=0.001, field=3000)
    assert_failed(reference.fit(synth.generate(opts).mag, model), Status.NOT_ELLIPSOID)


def test_numeric_when_the_solve_breaks_down(monkeypatch):
    def broken(_matrix: np.ndarray) -> np.ndarray:
        raise np.linalg.LinAlgError("not positive definite")

    monkeypatch.setattr(np.linalg, "cholesky", broken)
    assert_failed(reference.fit(sphere_points(100), "sphere"), Status.NUMERIC)


def test_bad_arguments_are_programming_errors():
    with pytest.raises(ValueError, match="unknown model"):
        reference.fit(sphere_points(10), "ellipse")
    with pytest.raises(ValueError, match="n x 3"):
        reference.fit(np.zeros((10, 2)), "full")
    with pytest.raises(ValueError, match="finite"):
        reference.fit(np.full((10, 3), np.nan), "full")


# ---- auto --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("opts", "model", "reason"),
    [
        (synth.SynthOptions(n=1000, axes=(1, 1, 1)), "sphere", "bic"),
        (synth.SynthOptions(n=1000, axes=(1.5, 1, 0.8), rotation="none"), "axis", "bic"),
        (synth.SynthOptions(n=1000, max_ratio=2.0), "full", "bic"),
        (synth.SynthOptions(n=300, coverage="yaw"), "planar", "coplanar"),
    ],
)
def test_auto_picks_the_model_the_data_support(opts, model, reason):
    r = reference.fit(synth.generate(opts).mag, "auto")
    assert r.ok and r.model == model and r.reason == reason
    if reason == "bic":
        assert set(r.model_residuals) == {"sphere", "axis", "full"}
        assert r.model_residuals[model] == r.residual_rms
        bics = {
            m: reference.bic(reference.fit(synth.generate(opts).mag, m)) for m in r.model_residuals
        }
        assert min(bics, key=bics.get) == model


def test_auto_takes_the_frobenius_answer_where_full_by_name_keeps_k4():
    # docs/MODELS.md, "auto": inside the k = 4 set `full` is the tutorial's fit, auto's
    # `full` the Frobenius one; with 20,000 samples at 3 % noise the latter's bias is less
    errors = {"full": [], "auto": []}
    for seed in range(3):
        s = synth.generate(synth.SynthOptions(n=20_000, noise=0.03, axes=(1.5, 1.2, 1), seed=seed))
        for model in errors:
            r = reference.fit(s.mag, model)
            assert r.ok and r.model == "full"
            assert r.branch == ("frobenius" if model == "auto" else "lg")
            errors[model].append(
                metrics.worst_direction_error_deg(r.a_inv, r.b, s.truth.a, s.truth.b))
    assert np.median(errors["auto"]) < 0.75 * np.median(errors["full"]), errors


def test_auto_removes_most_of_the_noise_bias_and_reports_the_plain_residual():
    # docs/MODELS.md, "auto": the chosen model solved again on moments corrected for the
    # noise variance its plain fit's residual implies; 20,000 samples at 3 % noise on a
    # hemisphere, where the plain fit's bias dominates
    ratios = []
    for seed in range(3):
        s = synth.generate(synth.SynthOptions(n=20_000, noise=0.03, axes=(1.5, 1.2, 1),
                                              coverage="hemisphere", seed=seed))
        corrected = reference.fit(s.mag, "auto")
        data = reference._Data(s.mag.astype(float))
        plain = reference._fit_model(data, corrected.model, reason="bic")
        assert corrected.ok and plain.ok and corrected.model == "full"
        assert corrected.residual_rms == plain.residual_rms
        assert corrected.error_deg == plain.error_deg
        errs = [metrics.worst_direction_error_deg(r.a_inv, r.b, s.truth.a, s.truth.b)
                for r in (corrected, plain)]
        ratios.append(errs[0] / errs[1])
    assert np.median(ratios) < 0.6, ratios


def test_auto_with_too_few_for_full_still_fits_sphere():
    r = reference.fit(sphere_points(15), "auto")
    assert r.ok and r.model in ("sphere", "axis")
    assert r.model_residuals["full"] == 0.0  # full failed (too_few)


def test_auto_returns_the_error_of_full_when_nothing_fits():
    assert_failed(reference.fit(sphere_points(5), "auto"), Status.TOO_FEW)


# ---- properties -------------------------------------------------------------------------


def test_translation_and_uniform_scale_move_the_result_exactly():
    data = synth.generate(synth.SynthOptions(n=800, max_ratio=2.0)).mag.astype(float)
    base = reference.fit(data, "full")
    shift, scale = np.array([1234.5, -987.0, 55.0]), 0.080
    moved = reference.fit((data + shift) * scale, "full")
    assert np.allclose(moved.b, (base.b + shift) * scale, rtol=1e-9, atol=1e-9)
    assert np.allclose(moved.a_inv, base.a_inv / scale, rtol=1e-9)
    assert moved.field == pytest.approx(base.field * scale, rel=1e-12)
    assert moved.residual_rms == pytest.approx(base.residual_rms, rel=1e-9)


@pytest.mark.parametrize("scale", [1e-200, 1e200])
def test_extreme_input_units_neither_overflow_nor_underflow(scale):
    data = synth.generate(synth.SynthOptions(n=300, max_ratio=2.0)).mag.astype(float)
    base = reference.fit(data, "auto")
    far = reference.fit(data * scale, "auto")  # squares of 1e200 would overflow unscaled
    assert far.ok and far.model == base.model
    assert far.field == pytest.approx(base.field * scale, rel=1e-9)
    assert np.allclose(far.b / scale, base.b, rtol=1e-9, atol=1e-9 * base.field)


def test_residual_is_computed_from_the_calibrated_samples():
    data = synth.generate(synth.SynthOptions(n=500, noise=0.01)).mag.astype(float)
    r = reference.fit(data, "full")
    h = r.calibrate(data)
    expected = math.sqrt(np.mean(((np.sum(h * h, axis=1) - 1) / 2) ** 2))
    assert r.residual_rms == pytest.approx(expected, rel=1e-12)
    assert r.residual_rms == pytest.approx(0.01, rel=0.2)


def test_a_inv_is_symmetric_positive_definite():
    r = reference.fit(synth.generate(synth.SynthOptions(n=600, max_ratio=3.0)).mag, "full")
    assert np.allclose(r.a_inv, r.a_inv.T, rtol=0, atol=1e-18)
    assert np.all(np.linalg.eigvalsh(r.a_inv) > 0)
    assert r.field == pytest.approx(1 / np.cbrt(np.linalg.det(r.a_inv)), rel=1e-9)


@pytest.mark.parametrize(
    ("coverage", "low", "high"),
    [("sphere", 1.0, 1.0), ("hemisphere", 0.6, 0.95), ("band", 0.2, 0.5)],
)
def test_coverage_tracks_the_orientations(coverage, low, high):
    r = reference.fit(synth.generate(synth.SynthOptions(n=3000, coverage=coverage)).mag, "full")
    assert r.ok and low <= r.coverage <= high
