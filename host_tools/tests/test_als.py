"""Adjusted least squares (ironfit.als): the noise correction of the sums and its fit.

Held to: the reference's fit when no correction is applied, unbiased corrected
moments (Monte Carlo), clearly smaller errors than the plain fit on noisy data,
ALS's own noise estimate and the board's second-difference estimate near the truth.
"""

from __future__ import annotations

import numpy as np
import pytest

from ironfit import als, core, csvio, frames, metrics, reference, synth
from ironfit.moments import EXPONENTS, moment_sums

FIELD = 6000.0  # counts
ROUNDING_VAR = 1.0 / 12.0  # counts^2: samples are rounded to whole counts


def recording(seed: int, noise: float, n: int = 1000, coverage: str = "sphere",
              axes: tuple[float, float, float] = (1.5, 1.22, 1.0),
              hard_iron: float = 2000.0) -> synth.Synthetic:
    return synth.generate(synth.SynthOptions(
        n=n, seed=seed, field=FIELD, noise=noise, axes=axes, coverage=coverage,
        max_hard_iron=hard_iron,
    ))  # fmt: skip


def errors(result, truth: synth.Truth) -> tuple[float, float]:
    assert result.ok, result.status
    return (
        metrics.worst_direction_error_deg(result.a_inv, result.b, truth.a, truth.b),
        metrics.b_error_relative(result.b, truth.b, truth.field),
    )


# ---- no correction: the reference's fit ------------------------------------------


@pytest.mark.parametrize("model", ["sphere", "axis", "full"])
@pytest.mark.parametrize(
    "axes, hard_iron",
    [((1.5, 1.22, 1.0), 2000.0), ((3.0, 1.73, 1.0), 20000.0), ((3.0, 3.0, 1.0), 2000.0)],
    ids=["ratio1.5", "ratio3-hi20k", "flat3:3:1"],
)
def test_zero_noise_variance_is_the_reference_fit(model, axes, hard_iron):
    s = recording(2, 0.005, axes=axes, hard_iron=hard_iron)
    ref = reference.fit(s.mag, model)
    out = als.fit_samples(s.mag, model, noise_var=0.0)
    r = out.result
    assert ref.ok and r.ok and out.noise_var == 0.0
    assert r.branch == ref.branch  # the flattened shapes take the Frobenius branch in both
    # Same estimator, frame and solve; only the moments' arithmetic differs (1e-15 measured).
    assert np.allclose(r.a_inv, ref.a_inv, rtol=1e-10, atol=1e-10 * np.abs(ref.a_inv).max())
    assert np.max(np.abs(r.b - ref.b)) < 1e-10 * ref.field
    assert r.field == pytest.approx(ref.field, rel=1e-10)
    assert r.residual_rms == pytest.approx(ref.residual_rms, rel=1e-8)


def test_flattened_shape_takes_the_same_branch_as_the_reference():
    s = recording(1, 0.005, axes=(3.0, 3.0, 1.0))
    assert als.fit_samples(s.mag, "full", noise_var=0.0).result.branch == "frobenius"


# ---- the correction itself ---------------------------------------------------------


def test_hermite_polynomials():
    assert als.hermite_terms(0) == ((0, 1),)
    assert als.hermite_terms(2) == ((0, 1), (1, -1))  # x^2 - s2
    assert als.hermite_terms(3) == ((0, 1), (1, -3))  # x^3 - 3 s2 x
    assert als.hermite_terms(4) == ((0, 1), (1, -6), (2, 3))  # x^4 - 6 s2 x^2 + 3 s2^2
    xyz = als.CORRECTION[als.MOMENT_INDEX[(2, 2, 0)]]  # (x^2 - s2)(y^2 - s2)
    assert sorted(xyz) == sorted(
        [(0, 1, als.MOMENT_INDEX[(2, 2, 0)]), (1, -1, als.MOMENT_INDEX[(2, 0, 0)]),
         (1, -1, als.MOMENT_INDEX[(0, 2, 0)]), (2, 1, 0)]
    )  # fmt: skip


def _mean_moments(w: np.ndarray) -> np.ndarray:
    """The 35 mean moments of the rows of w (reps x n x 3 -> reps x 35)."""
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    return np.stack([np.mean(x**a * y**b * z**c, axis=-1) for a, b, c in EXPONENTS], axis=-1)


def test_corrected_moments_are_unbiased():
    # Fixed clean points on an offset ellipsoid, many independent noise draws: the mean of
    # the corrected moments is the clean moments (within the Monte Carlo error), the raw
    # ones are off by their noise terms (E[x^2] by s2, E[x^4] by 6 s2 x0^2 + 3 s2^2).
    rng = np.random.default_rng(11)
    h = frames.random_rotations(rng, 300) @ np.array([0.0, 0.0, 1.0])
    clean = h @ np.diag([1.3, 1.0, 0.8]).T + np.array([0.2, -0.1, 0.05])
    sd, reps = 0.08, 2000
    noisy = clean + rng.normal(0.0, sd, (reps, *clean.shape))
    raw = _mean_moments(noisy)
    corrected = np.array([als.correct_moments(mu, sd**2) for mu in raw])
    truth = _mean_moments(clean[None])[0]
    stderr = corrected.std(axis=0) / np.sqrt(reps)
    z = (corrected.mean(axis=0)[1:] - truth[1:]) / stderr[1:]  # moment 0 is n / n = 1
    assert np.max(np.abs(z)) < 5.0
    assert corrected[:, 0].min() == corrected[:, 0].max() == 1.0
    for e in [(2, 0, 0), (4, 0, 0), (2, 2, 0)]:  # the low orders the bias lives in
        i = als.MOMENT_INDEX[e]
        assert abs(raw[:, i].mean() - truth[i]) / stderr[i] > 20.0


def test_zero_correction_is_the_identity():
    mu = np.random.default_rng(3).normal(size=35)
    assert np.array_equal(als.correct_moments(mu, 0.0), mu)


# ---- noisy data: the bias is gone -----------------------------------------------------


@pytest.mark.parametrize("variance", ["estimated", "given"])
def test_als_beats_the_plain_fit_at_3_percent_noise(variance):
    # Measured over seeds 1..5 with 5,000 samples (median worst-direction error, degrees):
    # whole sphere plain 0.32, ALS 0.14 (0.43x); hemisphere plain 1.3, ALS 0.26 (0.2x),
    # b error 0.0156 -> 0.0034 (0.22x). On the whole sphere b has no bias to remove
    # (symmetry): ALS leaves it as it was.
    given = None if variance == "estimated" else (0.03 * FIELD) ** 2 + ROUNDING_VAR
    for coverage, deg_ratio, b_ratio in (("sphere", 0.6, 1.2), ("hemisphere", 0.35, 0.4)):
        plain, fixed = [], []
        for seed in range(1, 6):
            s = recording(seed, 0.03, n=5000, coverage=coverage)
            plain.append(errors(reference.fit(s.mag, "full"), s.truth))
            fixed.append(errors(als.fit_samples(s.mag, "full", given).result, s.truth))
        p, f = np.median(plain, axis=0), np.median(fixed, axis=0)
        assert f[0] < deg_ratio * p[0], (coverage, p, f)
        assert f[1] < b_ratio * p[1], (coverage, p, f)
        # Seed by seed too, not only in the median.
        assert all(a[0] < b[0] for a, b in zip(fixed, plain)), coverage


def test_more_samples_now_help():
    # The plain fit's error stops falling with n (bias); ALS's keeps falling.
    s_small, s_large = recording(3, 0.03, n=1000), recording(3, 0.03, n=20000)
    plain = [errors(reference.fit(s.mag, "full"), s.truth)[0] for s in (s_small, s_large)]
    fixed = [errors(als.fit_samples(s.mag).result, s.truth)[0] for s in (s_small, s_large)]
    assert fixed[1] < 0.3 * fixed[0]
    assert fixed[1] < 0.3 * plain[1]


# ---- the noise variance ------------------------------------------------------------------


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_singularity_bound_estimates_the_noise(seed):
    s = recording(seed, 0.01, n=20000)
    out = als.fit_samples(s.mag)
    true_var = (0.01 * FIELD) ** 2 + ROUNDING_VAR
    assert out.noise_var == out.noise_var_bound  # none given: the estimate is applied
    assert out.noise_var_given is None
    assert out.noise_var_bound == pytest.approx(true_var, rel=0.05)


def test_the_corrected_matrix_is_singular_at_the_bound():
    s = recording(4, 0.01, n=5000)
    mom = als.scaled_moments(moment_sums(s.mag))
    bound_w = als.noise_var_bound(mom) / mom.sigma**2
    below = als.scatter(als.correct_moments(mom.mu, 0.999 * bound_w))
    above = als.scatter(als.correct_moments(mom.mu, 1.001 * bound_w))
    assert np.linalg.eigvalsh(below)[0] > 0.0
    assert np.linalg.eigvalsh(above)[0] < 0.0


def test_a_given_variance_above_the_bound_is_clipped():
    s = recording(5, 0.01)
    out = als.fit_samples(s.mag, noise_var=1e6)
    assert out.result.ok
    assert out.noise_var == out.noise_var_bound < 1e6
    assert out.noise_var_given == 1e6


def test_noise_free_data_have_a_bound_near_the_rounding():
    s = recording(6, 0.0)
    out = als.fit_samples(s.mag)
    assert out.noise_var_bound < 1.0  # counts^2: only the rounding to whole counts
    assert errors(out.result, s.truth)[0] < 0.01


def smooth_recording(noise: float, n: int = 3000, seed: int = 7) -> tuple[np.ndarray, float]:
    """A board turned smoothly at about 100 degrees/s, sampled at 50 Hz (time order)."""
    rng = np.random.default_rng(seed)
    dt, rate = 0.02, np.radians(100.0)  # s, rad/s
    t = np.arange(n) * dt
    axis = np.column_stack([np.sin(0.7 * t), np.cos(0.45 * t), 0.6 * np.sin(0.2 * t + 1.0)])
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    h = np.empty((n, 3))
    v = np.array([0.5, 0.0, -np.sqrt(0.75)])  # the field, 60 degrees below the horizon
    for k in range(n):  # rotate the field direction by rate * dt about the moving axis
        a, angle = axis[k], rate * dt
        v = v * np.cos(angle) + np.cross(a, v) * np.sin(angle) + a * (a @ v) * (1 - np.cos(angle))
        h[k] = v
    a_mat = FIELD * np.diag([1.3, 1.0, 0.77])
    m = h @ a_mat.T + np.array([800.0, -300.0, 150.0]) + rng.normal(0.0, noise * FIELD, (n, 3))
    return np.round(m), (noise * FIELD) ** 2 + ROUNDING_VAR


@pytest.mark.parametrize("noise", [0.005, 0.01, 0.03])
def test_second_differences_measure_the_noise_of_a_smooth_recording(noise):
    samples, true_var = smooth_recording(noise)
    # 3 x 3,000 second differences: about 2% statistical error, plus the trajectory's
    # own second difference (about 1% of s2 at 0.5% noise, less above).
    assert als.second_difference_noise_var(samples) == pytest.approx(true_var, rel=0.06)


def test_second_differences_refuse_too_little():
    with pytest.raises(ValueError, match="at least 3"):
        als.second_difference_noise_var(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="n x 3"):
        als.second_difference_noise_var(np.zeros((5, 2)))


def test_the_measured_variance_fits_as_well_as_the_estimate():
    samples, _ = smooth_recording(0.01, n=3000)
    measured = als.second_difference_noise_var(samples)
    a = als.fit_samples(samples.astype(np.int64), noise_var=measured)
    b = als.fit_samples(samples.astype(np.int64))
    assert a.result.ok and b.result.ok
    assert a.noise_var == pytest.approx(b.noise_var, rel=0.1)


# ---- what cannot be fitted ------------------------------------------------------------------


@pytest.mark.parametrize(
    "samples, status",
    [
        (np.tile([100, -200, 300], (50, 1)), "all_alike"),
        (np.array([[100, 0, 0], [0, 100, 0], [0, 0, 100]]), "too_few"),
        (np.column_stack([np.arange(40), 2 * np.arange(40), 3 * np.arange(40)]), "collinear"),
        (np.column_stack([np.arange(40) % 7, np.arange(40) // 7, np.zeros(40, int)]), "coplanar"),
    ],
    ids=["all-alike", "three", "line", "plane"],
)
def test_hopeless_data_are_a_status(samples, status):
    out = als.fit_samples(samples)
    assert out.result.status == status
    assert np.all(out.result.a_inv == 0.0)


def test_bad_arguments():
    s = recording(1, 0.01, n=100)
    with pytest.raises(ValueError, match="model"):
        als.fit_samples(s.mag, "planar")
    with pytest.raises(ValueError, match="noise variance"):
        als.fit_samples(s.mag, noise_var=-1.0)


def test_an_implausible_noise_estimate_is_not_applied():
    # 1% spikes of 1 to 3 x the field make the spread look like 10-30% noise: that is not
    # sensor noise, the Gaussian correction would be wrong, so the fit stays uncorrected.
    s = synth.generate(synth.SynthOptions(n=1000, seed=3, field=FIELD, noise=0.005,
                                          axes=(1.5, 1.22, 1.0), outliers=0.01))
    out = als.fit_samples(s.mag)
    assert not out.noise_plausible and out.noise_var == 0.0
    assert out.noise_var_bound > (als.NOISE_MAX_REL * FIELD) ** 2
    ref = reference.fit(s.mag, "full")
    assert np.allclose(out.result.a_inv, ref.a_inv, rtol=1e-10, atol=1e-12)
    # A variance the caller gives is the caller's word: applied (up to the bound).
    given = als.fit_samples(s.mag, noise_var=(0.005 * FIELD) ** 2)
    assert given.noise_plausible and given.noise_var == (0.005 * FIELD) ** 2


def test_real_noise_is_plausible():
    assert als.fit_samples(recording(1, 0.03).mag).noise_plausible


# ---- the C core built with IFIT_ALS: the board's float32 ------------------------------


@pytest.mark.usefixtures("core_als_lib")
def test_the_cores_float32_als_is_the_float64_als():
    worst_b = worst_a = 0.0
    for opts in synth.random_suite(40, seed=7):
        mag = synth.generate(opts).mag
        for model in ("sphere", "axis", "full"):
            host, board = fit_samples_f64(mag, model), core.fit(mag, model, als=True)
            assert board.status == host.status
            if host.ok:
                agree = metrics.agreement(board, host)
                worst_b, worst_a = max(worst_b, agree.b), max(worst_a, agree.a_inv)
    assert worst_b < 1e-5 and worst_a < 1e-4  # measured: 9e-7 and 4.0e-5 (11 halvings)


def fit_samples_f64(mag: np.ndarray, model: str):
    return als.fit_samples(mag, model).result


@pytest.mark.usefixtures("core_als_lib")
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_cores_als_removes_the_bias_the_plain_core_keeps(seed):
    s = recording(seed, 0.03, n=20000)
    plain, corrected = core.fit(s.mag, "full"), core.fit(s.mag, "full", als=True)
    (deg_plain, _), (deg_als, _) = errors(plain, s.truth), errors(corrected, s.truth)
    assert deg_als < 0.6 * deg_plain
    # the residual is still the samples' own (about the noise): not the corrected one
    assert corrected.residual_rms == pytest.approx(plain.residual_rms, rel=0.02)


@pytest.mark.usefixtures("core_als_lib")
def test_the_cores_als_leaves_spikes_alone():
    s = synth.generate(synth.SynthOptions(n=2000, seed=5, noise=0.005, outliers=0.01))
    plain, corrected = core.fit(s.mag, "full"), core.fit(s.mag, "full", als=True)
    assert not als.fit_samples(s.mag, "full").noise_plausible
    np.testing.assert_array_equal(corrected.b, plain.b)  # the estimate is not believed
    np.testing.assert_array_equal(corrected.a_inv, plain.a_inv)


@pytest.mark.usefixtures("core_als_lib")
def test_the_cores_als_keeps_the_published_fit_of_the_seed(seed_path):
    """The seed recording's misfit (not noise: its second differences say 13 counts) reads
    as 4.9% of the field: above NOISE_MAX_REL of sigma, so not applied."""
    mag = csvio.read_samples(seed_path, "6,7,8").raw_int16()
    plain, corrected = core.fit(mag, "full"), core.fit(mag, "full", als=True)
    np.testing.assert_array_equal(corrected.b, plain.b)
    np.testing.assert_array_equal(corrected.a_inv, plain.a_inv)
