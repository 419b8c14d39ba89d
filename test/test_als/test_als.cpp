// The noise-bias correction of the core built with IFIT_ALS (docs/MODELS.md,
// "Noise-bias correction"): its own noise estimate on data of known noise,
// and the fit it corrects. The host tests (host_tools/tests/test_als.py)
// check it against the float64 ALS and against the plain core.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "ifit_fit_int.h"
#include "ironfit.h"
#include "test_fit/synth.h"

static_assert(IFIT_ALS, "this suite needs the core built with IFIT_ALS");

namespace {

ifit_moments moments_of(const std::vector<synth::Sample> &v) {
  ifit_moments m;
  ifit_mom_init(&m);
  for (const synth::Sample &s : v) EXPECT_EQ(ifit_mom_add(&m, s.x, s.y, s.z), IFIT_OK);
  return m;
}

// ifit_noise_bound on the samples' centred moments (counts^2).
float bound_of(const std::vector<synth::Sample> &v) {
  const ifit_moments m = moments_of(v);
  ifit_centred cd;
  ifit_mom_centre(&m, &cd);
  return ifit_noise_bound(&cd);
}

synth::Truth shape(synth::Rng &rng, double field) {
  const double s[3] = {rng.range(1, 2), rng.range(1, 2), rng.range(1, 2)};
  const double b[3] = {rng.range(-5000, 5000), rng.range(-5000, 5000), rng.range(-5000, 5000)};
  return synth::make_truth(field, s, synth::random_rotation(rng), b);
}

}  // namespace

// The estimate is the noise variance per axis (plus the 1/12 count^2 of
// rounding to counts), to a few percent with 20,000 samples.
TEST(AlsBound, IsTheNoiseVariance) {
  synth::Rng rng(61);
  for (double noise : {0.003, 0.01, 0.03}) {
    const synth::Truth t = shape(rng, 3000);
    const double s2 = noise * t.field * noise * t.field + 1.0 / 12;
    const float est = bound_of(synth::samples(t, 20000, noise, rng));
    EXPECT_NEAR(est / s2, 1.0, 0.04) << "noise " << noise;
  }
}

// Without noise the only noise is the rounding to counts (1/12 count^2).
TEST(AlsBound, NoiselessDataGiveTheRoundingNoise) {
  synth::Rng rng(62);
  const synth::Truth t = shape(rng, 3000);
  const float est = bound_of(synth::samples(t, 5000, 0.0, rng));
  EXPECT_GE(est, 0.0f);
  EXPECT_LT(est, 0.25f);
}

// A spread above 5% of the field is not believed to be sensor noise: the
// bound says so (-1), and the fit is the uncorrected one and says so too
// (noise_rejected, which makes the device refuse the fit).
TEST(AlsBound, AnImplausibleSpreadIsRejectedAndSaid) {
  synth::Rng rng(65);
  const synth::Truth t = shape(rng, 3000);
  const std::vector<synth::Sample> wild = synth::samples(t, 3000, 0.10, rng);
  EXPECT_EQ(bound_of(wild), -1.0f);
  const ifit_moments m = moments_of(wild);
  ifit_result r, plain;
  ASSERT_EQ(ifit_fit(&m, IFIT_MODEL_FULL, &r), IFIT_OK);
  EXPECT_EQ(r.noise_rejected, 1);
  // uncorrected: what the running estimate (never corrected) gives
  ASSERT_EQ(ifit_fit_estimate(&m, IFIT_MODEL_FULL, &plain), IFIT_OK);
  for (int i = 0; i < 3; i++) EXPECT_EQ(r.b[i], plain.b[i]) << i;
  const ifit_moments calm = moments_of(synth::samples(t, 3000, 0.01, rng));
  ASSERT_EQ(ifit_fit(&calm, IFIT_MODEL_AUTO, &r), IFIT_OK);
  EXPECT_EQ(r.noise_rejected, 0);
  ASSERT_EQ(ifit_fit_estimate(&calm, IFIT_MODEL_AUTO, &r), IFIT_OK);
  EXPECT_EQ(r.noise_rejected, 0);  // the estimate makes no bound
}

// The corrected fit recovers the truth at 3% noise to its scatter (about
// 1.5e-3 in A with 20,000 samples), where the plain fit is off by its
// bias too (worst direction 4.8e-3 rad, the accuracy suite's median; the
// host test compares the two on the same samples).
TEST(AlsFit, RecoversTheTruthAtThreePercentNoise) {
  synth::Rng rng(63);
  for (int trial = 0; trial < 3; trial++) {
    const synth::Truth t = shape(rng, 3000);
    const ifit_moments m = moments_of(synth::samples(t, 20000, 0.03, rng));
    ifit_result r;
    ASSERT_EQ(ifit_fit(&m, IFIT_MODEL_FULL, &r), IFIT_OK);
    double worst = 0, db2 = 0;
    for (int i = 0; i < 3; i++) {
      db2 += (r.b[i] - t.b[i]) * (r.b[i] - t.b[i]);
      for (int j = 0; j < 3; j++) {
        double p = 0;
        for (int k = 0; k < 3; k++) p += r.a_inv[i * 3 + k] * t.a.m[k][j];
        worst = std::fmax(worst, std::fabs(p - (i == j ? 1.0 : 0.0)));
      }
    }
    EXPECT_LT(worst, 2.5e-3) << "trial " << trial;
    EXPECT_LT(std::sqrt(db2) / t.field, 2e-3) << "trial " << trial;
    // the residual is the samples' own: about the noise over the field
    EXPECT_NEAR(r.residual_rms, 0.03, 0.006);
  }
}

// With IFIT_ALS, auto predicts the error only of the models that may win
// (full, and a simpler winner solved again): the figure of that model
// alone; the running estimate predicts none.
TEST(AlsFit, AutoPredictsTheErrorOfItsModelAndTheEstimateNone) {
  synth::Rng rng(64);
  const double round[3] = {1, 1, 1}, b[3] = {400, -700, 1200};
  for (const synth::Truth &t : {shape(rng, 3000), synth::make_truth(3000, round, synth::identity(), b)}) {
    const ifit_moments m = moments_of(synth::samples(t, 1500, 0.01, rng));
    ifit_result a, alone, est;
    ASSERT_EQ(ifit_fit(&m, IFIT_MODEL_AUTO, &a), IFIT_OK);
    ASSERT_EQ(ifit_fit(&m, static_cast<ifit_model>(a.model), &alone), IFIT_OK);
    EXPECT_GT(a.error_deg, 0.0f);
    // (auto's moments went through more corrections in place: float rounding)
    EXPECT_NEAR(a.error_deg, alone.error_deg, 1e-3 * alone.error_deg) << int(a.model);
    ASSERT_EQ(ifit_fit_estimate(&m, IFIT_MODEL_SPHERE, &est), IFIT_OK);
    EXPECT_EQ(est.error_deg, 0.0f);
  }
}
