// The fit: every failure code with clean numbers, truth recovery for every
// model on synthetic data, the Li-Griffiths / Frobenius branch rule, auto's
// choices, sign normalisation, ifit_apply, and the seed recording.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "ifit_fit_int.h"
#include "ironfit.h"
#include "synth.h"

using synth::Pattern;
using synth::Rng;
using synth::Sample;
using synth::Truth;

namespace {

ifit_moments moments_of(const std::vector<Sample> &v) {
  ifit_moments m;
  ifit_mom_init(&m);
  for (const Sample &s : v) EXPECT_EQ(ifit_mom_add(&m, s.x, s.y, s.z), IFIT_OK);
  return m;
}

std::vector<float> numbers(const ifit_result &r) {
  std::vector<float> f(r.a_inv, r.a_inv + 9);
  f.insert(f.end(), r.b, r.b + 3);
  f.push_back(r.field);
  f.push_back(r.residual_rms);
  f.push_back(r.coverage);
  f.insert(f.end(), r.model_residual, r.model_residual + 3);
  return f;
}

// No NaN or Inf ever; on an error every number is zero.
void expect_clean(const ifit_result &r) {
  for (float x : numbers(r)) {
    EXPECT_TRUE(std::isfinite(x));
    if (r.status != IFIT_OK) {
      EXPECT_EQ(x, 0.0f);
    }
  }
  EXPECT_NE(r.model, IFIT_MODEL_AUTO);
}

ifit_status fit(const std::vector<Sample> &v, ifit_model model, ifit_result *r) {
  const ifit_moments m = moments_of(v);
  const ifit_status st = ifit_fit(&m, model, r);
  EXPECT_EQ(st, r->status);
  expect_clean(*r);
  return st;
}

// |b - b_true| / field and max |A_inv A_true - I| (A_true symmetric, so the
// product is the identity exactly when the fit is exact).
struct Errors {
  double b, a, field;
};

Errors errors(const ifit_result &r, const Truth &t) {
  Errors e{0, 0, std::fabs(r.field - t.field) / t.field};
  double d2 = 0;
  for (int i = 0; i < 3; i++) d2 += (r.b[i] - t.b[i]) * (r.b[i] - t.b[i]);
  e.b = std::sqrt(d2) / t.field;
  for (int i = 0; i < 3; i++) {
    for (int j = 0; j < 3; j++) {
      double p = 0;
      for (int k = 0; k < 3; k++) p += r.a_inv[i * 3 + k] * t.a.m[k][j];
      e.a = std::fmax(e.a, std::fabs(p - (i == j ? 1.0 : 0.0)));
    }
  }
  return e;
}

// (4J - I^2) / I^2 of the shape with axis scales s (Q ~ diag(1 / s^2)):
// positive inside the Li-Griffiths k = 4 set, 1/3 for a sphere.
double lg_margin(const double s[3]) {
  const double e[3] = {1 / (s[0] * s[0]), 1 / (s[1] * s[1]), 1 / (s[2] * s[2])};
  const double i = e[0] + e[1] + e[2], j = e[0] * e[1] + e[1] * e[2] + e[0] * e[2];
  return (4 * j - i * i) / (i * i);
}

// Axis scales up to 3:1, hard iron up to +-20,000 counts. Shapes within
// +-0.05 of the k = 4 boundary (near 2:2:1) are redrawn: there the
// Li-Griffiths estimate itself is biased by about the noise level (see
// FitTruth.NearTheK4Boundary), which is a property of the method.
Truth random_truth(Rng &rng, bool rotate, bool isotropic) {
  const double field = rng.range(1000, 4000);  // counts; 3 x field + 20,000 fits int16
  double s[3] = {1, 1, 1};
  while (!isotropic) {
    for (double &x : s) x = rng.range(1, 3);
    if (std::fabs(lg_margin(s)) >= 0.05) break;
  }
  const double b[3] = {rng.range(-20000, 20000), rng.range(-20000, 20000), rng.range(-20000, 20000)};
  return synth::make_truth(field, s, rotate ? synth::random_rotation(rng) : synth::identity(), b);
}

bool positive_definite(const float a[9]) {
  // Sylvester's criterion on the symmetric 3x3
  const double m1 = a[0];
  const double m2 = a[0] * a[4] - a[1] * a[3];
  const double m3 = a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6]) +
                    a[2] * (a[3] * a[7] - a[4] * a[6]);
  return m1 > 0 && m2 > 0 && m3 > 0;
}

const double kNoise = 0.002;  // 0.2 % of the field per axis
const int16_t kNoCentre[3] = {0, 0, 0};  // the quadric stage in w coordinates as they are

// Isotropic noise of `noise` x field counts seen through A^-1: RMS of the
// radial error of h, sqrt(trace(A^-2) / 3) x noise x field (A^-2 from the
// inverse of A^2 by its adjugate).
double noise_in_field_units(const Truth &t, double noise) {
  const synth::Mat3 a2 = synth::mul(t.a, t.a);
  const double(*m)[3] = a2.m;
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                     m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                     m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  const double tr_adj = (m[1][1] * m[2][2] - m[1][2] * m[2][1]) + (m[0][0] * m[2][2] - m[0][2] * m[2][0]) +
                        (m[0][0] * m[1][1] - m[0][1] * m[1][0]);
  return noise * t.field * std::sqrt(tr_adj / det / 3);
}

}  // namespace

// ---- failures -----------------------------------------------------------

TEST(FitErrors, BadArguments) {
  ifit_result r;
  const ifit_moments m = moments_of(std::vector<Sample>(30, Sample{1, 2, 3}));
  EXPECT_EQ(ifit_fit(nullptr, IFIT_MODEL_FULL, &r), IFIT_E_BAD_ARG);
  expect_clean(r);
  EXPECT_EQ(ifit_fit(&m, IFIT_MODEL_COUNT, &r), IFIT_E_BAD_ARG);
  expect_clean(r);
  EXPECT_EQ(ifit_fit(&m, 255, &r), IFIT_E_BAD_ARG);
  expect_clean(r);
  EXPECT_EQ(ifit_fit(&m, IFIT_MODEL_FULL, nullptr), IFIT_E_BAD_ARG);
  float h[3] = {7, 7, 7};
  const float in[3] = {1, 2, 3};
  EXPECT_EQ(ifit_apply(nullptr, in, h), IFIT_E_BAD_ARG);
  EXPECT_EQ(h[0] + h[1] + h[2], 0.0f);
  EXPECT_EQ(ifit_apply(&r, nullptr, h), IFIT_E_BAD_ARG);
  EXPECT_EQ(ifit_apply(&r, in, nullptr), IFIT_E_BAD_ARG);
  EXPECT_EQ(ifit_apply(&r, in, h), IFIT_E_BAD_ARG);  // r holds an error
}

TEST(FitErrors, TooFewPerModel) {
  Rng rng(1);
  const Truth t = random_truth(rng, true, false);
  const struct {
    ifit_model model;
    int min;
  } cases[] = {{IFIT_MODEL_SPHERE, 8}, {IFIT_MODEL_AXIS, 14}, {IFIT_MODEL_FULL, 20}, {IFIT_MODEL_PLANAR, 10}};
  for (const auto &c : cases) {
    ifit_result r;
    EXPECT_EQ(fit(synth::samples(t, c.min - 1, kNoise, rng), c.model, &r), IFIT_E_TOO_FEW);
    EXPECT_EQ(r.model, c.model);
    EXPECT_EQ(r.n, c.min - 1);
    EXPECT_NE(fit(synth::samples(t, c.min, kNoise, rng), c.model, &r), IFIT_E_TOO_FEW);
  }
  ifit_result r;
  EXPECT_EQ(fit({}, IFIT_MODEL_AUTO, &r), IFIT_E_TOO_FEW);
  EXPECT_EQ(fit(synth::samples(t, 7, kNoise, rng), IFIT_MODEL_AUTO, &r), IFIT_E_TOO_FEW);
  EXPECT_EQ(r.model, IFIT_MODEL_FULL);
}

TEST(FitErrors, AllAlike) {
  const std::vector<Sample> same(500, Sample{-1234, 567, 32767});
  for (ifit_model m = IFIT_MODEL_AUTO; m < IFIT_MODEL_COUNT; m++) {
    ifit_result r;
    EXPECT_EQ(fit(same, m, &r), IFIT_E_ALL_ALIKE) << ifit_model_name(m);
  }
  // planar looks at x-y only: only z varying is all alike for it
  std::vector<Sample> zonly;
  for (int i = 0; i < 100; i++) zonly.push_back({100, -100, static_cast<int16_t>(i * 37)});
  ifit_result r;
  EXPECT_EQ(fit(zonly, IFIT_MODEL_PLANAR, &r), IFIT_E_ALL_ALIKE);
  EXPECT_EQ(fit(zonly, IFIT_MODEL_FULL, &r), IFIT_E_COLLINEAR);
}

TEST(FitErrors, Collinear) {
  Rng rng(2);
  std::vector<Sample> line;
  for (int i = 0; i < 500; i++) {
    const double s = rng.range(-3000, 3000);
    line.push_back({static_cast<int16_t>(std::lrint(100 + s)), static_cast<int16_t>(std::lrint(-50 + 2 * s)),
                    static_cast<int16_t>(std::lrint(7 - 3 * s))});
  }
  for (ifit_model m = IFIT_MODEL_AUTO; m < IFIT_MODEL_COUNT; m++) {
    ifit_result r;
    EXPECT_EQ(fit(line, m, &r), IFIT_E_COLLINEAR) << ifit_model_name(m);
  }
}

TEST(FitErrors, CoplanarFor3dModels) {
  // a circle in a tilted plane: not yaw-only, so planar cannot fit it well either
  Rng rng(3);
  std::vector<Sample> circle;
  for (int i = 0; i < 800; i++) {
    const double a = rng.range(0, 2 * M_PI);
    const double u = 3000 * std::cos(a), w = 3000 * std::sin(a);
    circle.push_back({static_cast<int16_t>(std::lrint(500 + u * 0.8)), static_cast<int16_t>(std::lrint(-300 + w)),
                      static_cast<int16_t>(std::lrint(200 + u * 0.6))});
  }
  for (ifit_model m : {IFIT_MODEL_SPHERE, IFIT_MODEL_AXIS, IFIT_MODEL_FULL}) {
    ifit_result r;
    EXPECT_EQ(fit(circle, m, &r), IFIT_E_COPLANAR) << ifit_model_name(m);
  }
  ifit_result r;
  fit(circle, IFIT_MODEL_AUTO, &r);
  EXPECT_EQ(r.model, IFIT_MODEL_PLANAR);
  EXPECT_EQ(r.reason, IFIT_REASON_COPLANAR);
}

TEST(FitErrors, NotAnEllipsoid) {
  // Li-Griffiths (4J - I^2 > 0) and Fitzgibbon only admit ellipsoids, so
  // from real data the check fires on the axis ratio: 24 is above 20, and
  // the covariance is not yet flat enough to count as coplanar / collinear.
  Rng rng(4);
  const double s[3] = {24, 24, 1}, b[3] = {100, 200, 300};
  const Truth flat = synth::make_truth(3000, s, synth::random_rotation(rng), b);
  ifit_result r;
  EXPECT_EQ(fit(synth::samples(flat, 3000, 0.0005, rng), IFIT_MODEL_FULL, &r), IFIT_E_NOT_ELLIPSOID);
  const double s2[3] = {1, 1, 24};
  const Truth cigar = synth::make_truth(1500, s2, synth::identity(), b);
  EXPECT_EQ(fit(synth::samples(cigar, 3000, 0.0005, rng), IFIT_MODEL_AXIS, &r), IFIT_E_NOT_ELLIPSOID);
  EXPECT_EQ(r.model, IFIT_MODEL_AXIS);
}

TEST(FitInternals, QuadricCoefficientOrder) {
  // v = [a h b g f c p q r d]: Q packed by rows of its lower triangle. With
  // u = 0 and d = -1 (s = 1), A_inv = sqrtm(Q), so A_inv^2 gives Q back.
  const float v[IFIT_NV] = {2.0f, 0.5f, 1.5f, -0.25f, 0.125f, 1.0f, 0, 0, 0, -1};
  const float q[3][3] = {{2.0f, 0.5f, -0.25f}, {0.5f, 1.5f, 0.125f}, {-0.25f, 0.125f, 1.0f}};
  ifit_quadric qe;
  ASSERT_EQ(ifit_quadric_eig(v, 3, &qe), IFIT_OK);
  ifit_result r{};
  float s;
  ASSERT_EQ(ifit_quadric_calibrate(&qe, kNoCentre, 0, &r, &s), IFIT_OK);
  EXPECT_NEAR(s, 1.0f, 1e-6);
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) {
      double x = 0;
      for (int k = 0; k < 3; k++) x += r.a_inv[i * 3 + k] * r.a_inv[k * 3 + j];
      EXPECT_NEAR(x, q[i][j], 1e-5) << i << "," << j;
    }
}

TEST(FitErrors, QuadricChecks) {
  // The quadric stage on its own: indefinite Q, imaginary ellipsoid (s <= 0),
  // axis ratio above 20, and the ratio just below the limit (v = [a h b g f
  // c p q r d]).
  const struct {
    float v[IFIT_NV];
    ifit_status expect;
  } cases[] = {
      {{1, 0, 1, 0, 0, -1, 0, 0, 0, -1}, IFIT_E_NOT_ELLIPSOID},       // hyperboloid
      {{1, 0, 1, 0, 0, 1, 0, 0, 0, 1}, IFIT_E_NOT_ELLIPSOID},         // x^2+y^2+z^2 = -1
      {{401, 0, 1, 0, 0, 1, 0, 0, 0, -1}, IFIT_E_NOT_ELLIPSOID},      // ratio sqrt(401) > 20
      {{399, 0, 1, 0, 0, 1, 0, 0, 0, -1}, IFIT_OK},                   // ratio < 20
      {{-2, 0, -1, 0, 0, -1, 0.5f, 0, 0, 1}, IFIT_OK},                // negative sign: fine
  };
  for (const auto &c : cases) {
    ifit_quadric q;
    ASSERT_EQ(ifit_quadric_eig(c.v, 3, &q), IFIT_OK);
    ifit_result r{};
    float sv;
    EXPECT_EQ(ifit_quadric_calibrate(&q, kNoCentre, 0, &r, &sv), c.expect) << c.v[0];
  }
}

TEST(FitErrors, OverflowForEveryModel) {
  Rng rng(5);
  const Truth t = random_truth(rng, true, false);
  const std::vector<Sample> v = synth::samples(t, IFIT_MOM_MAX_N, kNoise, rng);
  ifit_moments m = moments_of(v);
  ifit_result ok;
  EXPECT_EQ(ifit_fit(&m, IFIT_MODEL_FULL, &ok), IFIT_OK);  // 65,535 are fine
  EXPECT_EQ(ifit_mom_add(&m, 1, 2, 3), IFIT_E_OVERFLOW);
  for (ifit_model model = IFIT_MODEL_AUTO; model < IFIT_MODEL_COUNT; model++) {
    ifit_result r;
    EXPECT_EQ(ifit_fit(&m, model, &r), IFIT_E_OVERFLOW);
    expect_clean(r);
  }
}

TEST(FitErrors, CodesHaveNamesAndMessages) {
  const char *names[] = {"ok", "too_few", "all_alike", "collinear", "coplanar",
                         "not_ellipsoid", "overflow", "bad_arg", "numeric"};
  for (ifit_status s = 0; s < IFIT_STATUS_COUNT; s++) {
    EXPECT_STREQ(ifit_status_name(s), names[s]);
    EXPECT_GT(std::string(ifit_status_message(s)).size(), 10u);
  }
  EXPECT_STREQ(ifit_status_name(IFIT_STATUS_COUNT), "unknown");
  EXPECT_STREQ(ifit_status_message(200), "unknown status code");
  const char *models[] = {"auto", "sphere", "axis", "full", "planar"};
  for (ifit_model m = 0; m < IFIT_MODEL_COUNT; m++) EXPECT_STREQ(ifit_model_name(m), models[m]);
  EXPECT_STREQ(ifit_model_name(IFIT_MODEL_COUNT), "unknown");
}

// ---- truth recovery -------------------------------------------------------

namespace {

void expect_recovers(const char *what, ifit_model model, bool rotate, bool isotropic, int seeds) {
  for (int seed = 0; seed < seeds; seed++) {
    SCOPED_TRACE(std::string(what) + " seed " + std::to_string(seed));
    Rng rng(100 + seed);
    const Truth t = random_truth(rng, rotate, isotropic);
    ifit_result r;
    ASSERT_EQ(fit(synth::samples(t, 2000, kNoise, rng), model, &r), IFIT_OK);
    const Errors e = errors(r, t);
    const double sn = noise_in_field_units(t, kNoise);
    EXPECT_LT(e.b, 5e-4);
    EXPECT_LT(e.a, 1e-3);
    EXPECT_LT(e.field, 5e-4);
    EXPECT_TRUE(positive_definite(r.a_inv));
    EXPECT_NEAR(r.residual_rms, sn, 0.3 * sn);
    EXPECT_EQ(r.model, model);
    EXPECT_EQ(r.n, 2000);
  }
}

}  // namespace

TEST(FitTruth, Sphere) { expect_recovers("sphere", IFIT_MODEL_SPHERE, false, true, 10); }
TEST(FitTruth, AxisOnAxisAlignedSoftIron) { expect_recovers("axis", IFIT_MODEL_AXIS, false, false, 10); }
TEST(FitTruth, FullOnRotatedSoftIron) { expect_recovers("full", IFIT_MODEL_FULL, true, false, 30); }
TEST(FitTruth, FullOnSimplerDistortions) {
  expect_recovers("full/sphere", IFIT_MODEL_FULL, false, true, 5);
  expect_recovers("full/axis", IFIT_MODEL_FULL, false, false, 5);
}

TEST(FitTruth, NearTheK4BoundaryLiGriffithsStaysWithinTheNoise) {
  // 2.12 : 1.08 : 2.20 sits just inside the k = 4 set: the answer is
  // Li-Griffiths, and its error is of the order of the noise, not below it.
  Rng rng(109);
  const double s[3] = {2.12064, 1.08409, 2.20197}, b[3] = {2538, 10784, 14201};
  ASSERT_GT(lg_margin(s), 0.0);
  ASSERT_LT(lg_margin(s), 0.01);
  const Truth t = synth::make_truth(3565, s, synth::random_rotation(rng), b);
  ifit_result r;
  ASSERT_EQ(fit(synth::samples(t, 2000, kNoise, rng), IFIT_MODEL_FULL, &r), IFIT_OK);
  EXPECT_EQ(r.branch, IFIT_BRANCH_LG);
  const Errors e = errors(r, t);
  EXPECT_LT(e.a, 2 * noise_in_field_units(t, kNoise));
  EXPECT_LT(e.b, 5e-4);
}

TEST(FitTruth, PlanarOnYawOnlyData) {
  for (int seed = 0; seed < 10; seed++) {
    SCOPED_TRACE(seed);
    Rng rng(200 + seed);
    // x-y soft iron (rotated in the plane), z uncoupled
    const double s[3] = {rng.range(1, 2), rng.range(1, 2), 1};
    const double b[3] = {rng.range(-20000, 20000), rng.range(-20000, 20000), rng.range(-5000, 5000)};
    const Truth t = synth::make_truth(rng.range(2000, 4000), s, synth::rotation_z(rng.range(0, 180)), b);
    ifit_result r;
    ASSERT_EQ(fit(synth::samples(t, 1000, kNoise, rng, Pattern::kYaw), IFIT_MODEL_PLANAR, &r), IFIT_OK);
    // the horizontal circle has radius cos(60 deg) in field units
    const double c = 0.5;
    for (int i = 0; i < 2; i++) {
      EXPECT_NEAR(r.b[i], t.b[i], 1e-3 * t.field);
      for (int j = 0; j < 2; j++) {
        double p = 0;
        for (int k = 0; k < 2; k++) p += r.a_inv[i * 3 + k] * c * t.a.m[k][j];
        EXPECT_NEAR(p, i == j ? 1.0 : 0.0, 3e-3);
      }
    }
    EXPECT_EQ(r.b[2], 0.0f);  // unobservable, not offset
    EXPECT_EQ(r.a_inv[2], 0.0f);
    EXPECT_EQ(r.a_inv[6], 0.0f);
    EXPECT_FLOAT_EQ(r.a_inv[8], 1.0f / r.field);
    // the field of the x-y ellipse: geometric mean of its two radii
    const double det2 = t.a.m[0][0] * t.a.m[1][1] - t.a.m[0][1] * t.a.m[1][0];
    EXPECT_NEAR(r.field, c * std::sqrt(det2), 2e-3 * t.field);
  }
}

// ---- internals the solver relies on ---------------------------------------------

TEST(FitInternals, FactoredScatterMatrixMatchesTheSamples) {
  // ifit_reduce from the moments against S / n = mean(D D^T) built in double
  // from the samples themselves (same centre and scale): the Cholesky factor
  // of S with the ridge on the quadratic block's diagonal.
  Rng rng(640);
  const Truth t = random_truth(rng, true, false);
  const std::vector<Sample> v = synth::samples(t, 1000, kNoise, rng);
  const ifit_moments m = moments_of(v);
  ifit_centred cd;
  ifit_mom_centre(&m, &cd);
  const int k = 11;
  ifit_wmom w;
  w.mu = cd.mu;
  w.k = k;
  const struct {
    ifit_model model;
    int q, p;
  } cases[] = {{IFIT_MODEL_SPHERE, 4, 1}, {IFIT_MODEL_AXIS, 4, 3}, {IFIT_MODEL_FULL, 4, 6}, {IFIT_MODEL_PLANAR, 3, 3}};
  for (const auto &c : cases) {
    SCOPED_TRACE(ifit_model_name(c.model));
    const int n = c.q + c.p;
    // the model's columns, linear block first (docs/MODELS.md's design vector)
    std::vector<std::vector<double>> cols(n, std::vector<double>(v.size()));
    for (size_t s = 0; s < v.size(); s++) {
      const double x = std::ldexp(v[s].x - cd.c[0], -k), y = std::ldexp(v[s].y - cd.c[1], -k),
                   z = std::ldexp(v[s].z - cd.c[2], -k);
      const bool planar = c.model == IFIT_MODEL_PLANAR;
      std::vector<double> d = planar ? std::vector<double>{2 * x, 2 * y, 1} : std::vector<double>{2 * x, 2 * y, 2 * z, 1};
      if (c.model == IFIT_MODEL_SPHERE) d.push_back(x * x + y * y + z * z);
      if (c.model == IFIT_MODEL_AXIS) d.insert(d.end(), {x * x, y * y, z * z});
      if (c.model == IFIT_MODEL_FULL) d.insert(d.end(), {x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y});
      if (planar) d.insert(d.end(), {x * x, y * y, 2 * x * y});
      for (int i = 0; i < n; i++) cols[i][s] = d[i];
    }
    std::vector<double> sd(n * n);  // S / n (+ ridge) in double
    ifit_reduced red;
    ASSERT_EQ(ifit_reduce(&w, c.model, &red), IFIT_OK);
    ASSERT_EQ(red.q, c.q);
    ASSERT_EQ(red.p, c.p);
    for (int i = 0; i < n; i++)
      for (int j = 0; j <= i; j++) {
        double sij = 0;
        for (size_t s = 0; s < v.size(); s++) sij += cols[i][s] * cols[j][s];
        sd[i * n + j] = sd[j * n + i] = sij / static_cast<double>(v.size()) + (i == j && i >= c.q ? red.delta : 0.0);
      }
    // backward error: L L^T = S + delta to float precision of the entries' scale
    for (int i = 0; i < n; i++)
      for (int j = 0; j <= i; j++) {
        double x = 0;
        for (int kk = 0; kk <= j; kk++) x += red.f[IFIT_PK(i, kk)] * red.f[IFIT_PK(j, kk)];
        EXPECT_NEAR(x, sd[i * n + j], 2e-6 * std::sqrt(sd[i * n + i] * sd[j * n + j])) << i << "," << j;
      }
    EXPECT_GT(red.delta, 0.0f);
  }
}

TEST(FitInternals, FrobeniusConditionFromInvariants) {
  // outside the k = 4 set: a flattened 3:3:1 ellipsoid (Q ~ diag(1/9, 1/9, 1)), either sign
  const float flat[IFIT_NV] = {1.0f / 9, 0, 1.0f / 9, 0, 0, 1, 0, 0, 0, -1};
  float neg[IFIT_NV];
  for (int i = 0; i < IFIT_NV; i++) neg[i] = -flat[i];
  // inside: a sphere and a 1.5:1.2:1 ellipsoid; not an ellipsoid: a hyperboloid
  const float sphere[IFIT_NV] = {1, 0, 1, 0, 0, 1, 0, 0, 0, -1};
  const float round[IFIT_NV] = {1 / 2.25f, 0, 1 / 1.44f, 0, 0, 1, 0, 0, 0, -1};
  const float hyper[IFIT_NV] = {1, 0, 1, 0, 0, -0.1f, 0, 0, 0, -1};
  for (uint8_t any = 0; any < 2; any++) {
    SCOPED_TRACE(any ? "auto's rule: any ellipsoid" : "by name: outside k = 4 only");
    EXPECT_TRUE(ifit_quadric_frobenius_stands(flat, any));
    EXPECT_TRUE(ifit_quadric_frobenius_stands(neg, any));
    EXPECT_EQ(ifit_quadric_frobenius_stands(sphere, any), any);
    EXPECT_EQ(ifit_quadric_frobenius_stands(round, any), any);
    EXPECT_FALSE(ifit_quadric_frobenius_stands(hyper, any));
  }
}

TEST(FitInternals, LinearAlgebraKernels) {
  // A = R diag(lambda) R^T, 6 x 6, one eigenvalue far above the rest (like K)
  Rng rng(42);
  const double lambda[6] = {-3.0, -1.5, 0.25, 0.5, 2.0, 40.0};
  double r6[6][6];
  for (auto &row : r6)
    for (double &x : row) x = rng.gauss();
  for (int j = 0; j < 6; j++) {  // Gram-Schmidt: orthonormal columns
    for (int k = 0; k < j; k++) {
      double d = 0;
      for (int i = 0; i < 6; i++) d += r6[i][j] * r6[i][k];
      for (int i = 0; i < 6; i++) r6[i][j] -= d * r6[i][k];
    }
    double n = 0;
    for (int i = 0; i < 6; i++) n += r6[i][j] * r6[i][j];
    for (int i = 0; i < 6; i++) r6[i][j] /= std::sqrt(n);
  }
  float a[IFIT_PK_SIZE(6)], work[IFIT_PK_SIZE(6)], v[36];
  for (int i = 0; i < 6; i++)
    for (int j = 0; j <= i; j++) {
      double x = 0;
      for (int k = 0; k < 6; k++) x += r6[i][k] * lambda[k] * r6[j][k];
      a[IFIT_PK(i, j)] = static_cast<float>(x);
    }
  std::copy(a, a + IFIT_PK_SIZE(6), work);
  ASSERT_TRUE(ifit_jacobi(work, v, 6, IFIT_JACOBI_FULL));
  std::vector<float> ev;
  for (int i = 0; i < 6; i++) ev.push_back(work[IFIT_PK(i, i)]);
  std::sort(ev.begin(), ev.end());
  for (int i = 0; i < 6; i++) EXPECT_NEAR(ev[i], lambda[i], 1e-5);
  for (int k = 0; k < 6; k++) {  // A v_k = lambda_k v_k
    for (int i = 0; i < 6; i++) {
      double av = 0;
      for (int j = 0; j < 6; j++) av += a[ifit_pk(i, j)] * v[j * 6 + k];
      EXPECT_NEAR(av, work[IFIT_PK(k, k)] * v[i * 6 + k], 2e-5);
    }
  }
  // the top eigenvector by inverse iteration from a bound just above 40,
  // given the negated matrix
  float w[6];
  for (int i = 0; i < IFIT_PK_SIZE(6); i++) work[i] = -a[i];
  ASSERT_TRUE(ifit_top_eigvec(work, 6, 40.001f, w));
  double dot = 0;
  for (int i = 0; i < 6; i++) dot += w[i] * r6[i][5];
  EXPECT_NEAR(std::fabs(dot), 1.0, 1e-6);
  // a bound below the top eigenvalue is refused (not positive definite)
  for (int i = 0; i < IFIT_PK_SIZE(6); i++) work[i] = -a[i];
  EXPECT_FALSE(ifit_top_eigvec(work, 6, 39.0f, w));
  // Cholesky refuses an indefinite matrix
  std::copy(a, a + IFIT_PK_SIZE(6), work);
  EXPECT_FALSE(ifit_chol(work, 6));
  // in two steps, the leading block first, gives the same factor
  float spd6[IFIT_PK_SIZE(6)], whole[IFIT_PK_SIZE(6)];
  for (int i = 0; i < 6; i++)
    for (int j = 0; j <= i; j++) {
      double x = i == j ? 1.0 : 0.0;
      for (int kk = 0; kk < 6; kk++) x += r6[i][kk] * std::fabs(lambda[kk]) * r6[j][kk];
      spd6[IFIT_PK(i, j)] = whole[IFIT_PK(i, j)] = static_cast<float>(x);
    }
  ASSERT_TRUE(ifit_chol(whole, 6));
  ASSERT_TRUE(ifit_chol_cols(spd6, 6, 0, 2));
  EXPECT_NE(spd6[IFIT_PK(3, 3)], whole[IFIT_PK(3, 3)]);  // not yet factored
  ASSERT_TRUE(ifit_chol_cols(spd6, 6, 2, 6));
  for (int i = 0; i < IFIT_PK_SIZE(6); i++) EXPECT_FLOAT_EQ(spd6[i], whole[i]) << i;
  // forward and back substitution with the trailing 4 x 4 block of the factor
  float b4[4] = {1, -2, 0.5f, 3}, y4[4];
  std::copy(b4, b4 + 4, y4);
  ifit_tri_solve(whole, 6, y4, 2);
  for (int i = 0; i < 4; i++) {  // L_block y = b
    double r = 0;
    for (int kk = 0; kk <= i; kk++) r += whole[IFIT_PK(i + 2, kk + 2)] * y4[kk];
    EXPECT_NEAR(r, b4[i], 1e-5) << i;
  }
  std::copy(b4, b4 + 4, y4);
  ifit_tri_solve_t(whole, 6, y4, 2);
  for (int i = 0; i < 4; i++) {  // L_block^T x = b
    double r = 0;
    for (int kk = i; kk < 4; kk++) r += whole[IFIT_PK(kk + 2, i + 2)] * y4[kk];
    EXPECT_NEAR(r, b4[i], 1e-5) << i;
  }
  // L L^T, and solves with all of L
  float spd[IFIT_PK_SIZE(3)] = {4, 2, 5, 1, 2, 6}, l[IFIT_PK_SIZE(3)];
  std::copy(spd, spd + 6, l);
  ASSERT_TRUE(ifit_chol(l, 3));
  for (int i = 0; i < 3; i++)
    for (int j = 0; j <= i; j++) {
      double x = 0;
      for (int k = 0; k <= j; k++) x += l[IFIT_PK(i, k)] * l[IFIT_PK(j, k)];
      EXPECT_NEAR(x, spd[IFIT_PK(i, j)], 1e-5);
    }
  float b[3] = {1, 2, 3};
  ifit_tri_solve(l, 3, b, 0);
  ifit_tri_solve_t(l, 3, b, 0);  // b = spd^-1 (1, 2, 3)
  for (int i = 0; i < 3; i++) {
    double x = 0;
    for (int j = 0; j < 3; j++) x += spd[ifit_pk(i, j)] * b[j];
    EXPECT_NEAR(x, i + 1.0, 1e-5);
  }
}

TEST(FitErrors, NumericOnSumsNoSamplesCanGive) {
  // Real sums with the quartic ones zeroed: S is then far from positive
  // semi-definite, so not even the ridge's floor makes M' positive definite.
  Rng rng(710);
  const Truth t = random_truth(rng, true, false);
  ifit_moments m = moments_of(synth::samples(t, 1000, kNoise, rng));
  for (ifit_i96 &q : m.s4) q = ifit_i96{{0, 0, 0}};
  for (ifit_model model = IFIT_MODEL_AUTO; model < IFIT_MODEL_COUNT; model++) {
    ifit_result r;
    EXPECT_EQ(ifit_fit(&m, model, &r), IFIT_E_NUMERIC) << ifit_model_name(model);
    expect_clean(r);
  }
}

// ---- noise-free data: the ridge's floor (docs/MODELS.md) --------------------

namespace {

// Fits `model` on noise-free data (rounding to counts only) of truth t and
// checks it against the truth within what the rounding allows.
void expect_noise_free_fit(const Truth &t, ifit_model model, Rng &rng) {
  const bool planar = model == IFIT_MODEL_PLANAR;
  ifit_result r;
  ASSERT_EQ(fit(synth::samples(t, 1000, 0.0, rng, planar ? Pattern::kYaw : Pattern::kSphere), model, &r), IFIT_OK);
  // rounding to counts is noise of 0.29 counts per axis
  const double q = 0.29 / t.field;
  if (planar) {  // the horizontal circle has radius cos(60 deg) in field units
    for (int i = 0; i < 2; i++) {
      EXPECT_NEAR(r.b[i], t.b[i], (3e-5 + 2 * q) * t.field);
      for (int j = 0; j < 2; j++) {
        double p = 0;
        for (int k = 0; k < 2; k++) p += r.a_inv[i * 3 + k] * 0.5 * t.a.m[k][j];
        EXPECT_NEAR(p, i == j ? 1.0 : 0.0, 5e-5 + 8 * q);
      }
    }
  } else {
    const Errors e = errors(r, t);
    EXPECT_LT(e.b, 3e-5 + 2 * q);
    EXPECT_LT(e.a, 5e-5 + 4 * q);
    EXPECT_LT(e.field, 3e-5 + 2 * q);
  }
  // the float32 floor of the residual (lib/ironfit/README.md), or the rounding
  EXPECT_LT(r.residual_rms, 4e-4 + 2 * q);
}

}  // namespace

TEST(FitNoiseFree, EveryModelSizeAndHardIronFitsAndRecoversTheTruth) {
  // Fields of 500 to 20,000 counts, hard iron from none to the edge of int16;
  // sphere, axis-aligned, rotated and x-y-only soft iron. With noise below
  // float32's resolution of the moments the plain ridge fails now and then
  // (the floor then takes over); every fit must succeed.
  const double fields[] = {500, 3000, 8000, 20000};
  for (double field : fields) {
    for (int iron = 0; iron < 3; iron++) {
      for (int rep = 0; rep < 3; rep++) {
        SCOPED_TRACE("field " + std::to_string(field) + " iron " + std::to_string(iron) + " rep " + std::to_string(rep));
        Rng rng(static_cast<uint64_t>(720 + 10 * iron + rep + field));
        const double reach = iron == 0 ? 0.0 : (iron == 1 ? 2000.0 : 31500.0 - 1.5 * field);
        const double b[3] = {rng.range(-reach, reach), rng.range(-reach, reach), rng.range(-reach, reach)};
        const double round[3] = {1, 1, 1}, aligned[3] = {1.4, 1, 0.8}, planar_s[3] = {1.3, 1, 1};
        expect_noise_free_fit(synth::make_truth(field, round, synth::identity(), b), IFIT_MODEL_SPHERE, rng);
        expect_noise_free_fit(synth::make_truth(field, aligned, synth::identity(), b), IFIT_MODEL_AXIS, rng);
        expect_noise_free_fit(synth::make_truth(field, aligned, synth::random_rotation(rng), b), IFIT_MODEL_FULL, rng);
        expect_noise_free_fit(synth::make_truth(field, planar_s, synth::rotation_z(rng.range(0, 180)), b),
                              IFIT_MODEL_PLANAR, rng);
      }
    }
  }
}

TEST(FitNoiseFree, TwentyThousandCountSpheres) {
  // The data that used to give `numeric` in 14 of 60 fits (the plain ridge
  // below float32's resolution): all fit now, for every 3-D model.
  const double s[3] = {1, 1, 1}, b[3] = {100, -200, 300};
  const Truth t = synth::make_truth(20000, s, synth::identity(), b);
  for (int seed = 0; seed < 20; seed++) {
    SCOPED_TRACE(seed);
    Rng rng(700 + seed);
    const std::vector<Sample> v = synth::samples(t, 1000, 0.0, rng);
    for (ifit_model m : {IFIT_MODEL_SPHERE, IFIT_MODEL_AXIS, IFIT_MODEL_FULL, IFIT_MODEL_AUTO}) {
      ifit_result r;
      ASSERT_EQ(fit(v, m, &r), IFIT_OK) << ifit_model_name(m);
      const Errors e = errors(r, t);
      EXPECT_LT(e.b, 1e-5);
      EXPECT_LT(e.a, 3e-5);
      EXPECT_LT(r.residual_rms, 4e-4);
    }
  }
}

TEST(FitNoiseFree, TheFloorOnlyWhereNeeded) {
  // The floor moves an answer by up to about 2e-5 relative: data that do not
  // need it keep the plain ridge, whose delta is 2^-22 trace(M) / p.
  Rng rng(730);
  const Truth t = random_truth(rng, true, false);
  const ifit_moments m = moments_of(synth::samples(t, 2000, kNoise, rng));
  ifit_centred cd;
  ifit_mom_centre(&m, &cd);
  ifit_wmom w;
  w.mu = cd.mu;
  w.k = 12;
  ifit_reduced red;
  ASSERT_EQ(ifit_reduce(&w, IFIT_MODEL_FULL, &red), IFIT_OK);
  // trace(S11) in these coordinates: the 6 quadratic columns' mean squares
  double trace11 = 0;
  const uint8_t quad[6][3] = {{2, 0, 0}, {0, 2, 0}, {0, 0, 2}, {0, 1, 1}, {1, 0, 1}, {1, 1, 0}};
  for (const auto &e : quad) {
    const double coef = (e[0] == 2 || e[1] == 2 || e[2] == 2) ? 1 : 4;
    trace11 += coef * cd.mu[ifit_mom_index(2 * e[0], 2 * e[1], 2 * e[2])] * std::ldexp(1.0, -48);
  }
  EXPECT_LT(red.delta, 0.1 * std::ldexp(trace11, -20));
  EXPECT_GT(red.delta, 0.0f);
}

// ---- the Li-Griffiths / Frobenius branch rule --------------------------------

TEST(FitBranch, FlattenedEllipsoidTakesTheFrobeniusBranch) {
  Rng rng(300);
  const double s[3] = {3, 3, 1}, b[3] = {1500, -2500, 800};
  const Truth t = synth::make_truth(2500, s, synth::random_rotation(rng), b);
  const std::vector<Sample> v = synth::samples(t, 3000, kNoise, rng);
  ifit_result r;
  ASSERT_EQ(fit(v, IFIT_MODEL_FULL, &r), IFIT_OK);
  EXPECT_EQ(r.branch, IFIT_BRANCH_FROBENIUS);
  const Errors e = errors(r, t);
  EXPECT_LT(e.b, 1e-3);
  EXPECT_LT(e.a, 2e-3);

  // The k = 4 answer on the same data is a different, wrong ellipsoid.
  const ifit_moments m = moments_of(v);
  ifit_centred cd;
  ifit_mom_centre(&m, &cd);
  ifit_wmom w;
  w.mu = cd.mu;
  w.k = 12;
  ifit_reduced red;
  ASSERT_EQ(ifit_reduce(&w, IFIT_MODEL_FULL, &red), IFIT_OK);
  ifit_branch_work work;
  float n2;
  ASSERT_EQ(ifit_solve_branch(&red, IFIT_MODEL_FULL, IFIT_BRANCH_LG, &work, &n2), IFIT_OK);
  ifit_quadric qe;
  ASSERT_EQ(ifit_quadric_eig(work.quad.v, 3, &qe), IFIT_OK);
  const float *ev = qe.e;  // 4J - I^2 > 0: inside the k = 4 set, so not the truth
  const float i1 = ev[0] + ev[1] + ev[2], j2 = ev[0] * ev[1] + ev[1] * ev[2] + ev[0] * ev[2];
  EXPECT_GT(4 * j2 - i1 * i1, 0.0f);
  ifit_result cal{};
  float sv;
  if (ifit_quadric_calibrate(&qe, cd.c, 12, &cal, &sv) == IFIT_OK) {
    const double ratio = static_cast<double>(cal.field) / t.field;
    const double ab = std::fabs(cal.a_inv[0] * t.a.m[0][0] - 1);
    EXPECT_TRUE(std::fabs(ratio - 1) > 0.01 || ab > 0.01) << "k = 4 unexpectedly right";
  }
}

TEST(FitBranch, RounderEllipsoidsKeepLiGriffiths) {
  Rng rng(301);
  const double shapes[][3] = {{1.5, 1.2, 1}, {1, 1, 1}, {3, 1, 1}, {1.9, 1.9, 1}};
  for (const auto &s : shapes) {
    SCOPED_TRACE(s[0]);
    const double b[3] = {-700, 900, 12000};
    const Truth t = synth::make_truth(3000, s, synth::random_rotation(rng), b);
    ifit_result r;
    ASSERT_EQ(fit(synth::samples(t, 2000, kNoise, rng), IFIT_MODEL_FULL, &r), IFIT_OK);
    EXPECT_EQ(r.branch, IFIT_BRANCH_LG);
    EXPECT_LT(errors(r, t).b, 1e-3);
    EXPECT_LT(errors(r, t).a, 2e-3);
  }
  // axis takes the same rule with its own Frobenius normalisation
  const double flat[3] = {3, 3, 1}, b[3] = {10, 20, 30};
  const Truth t = synth::make_truth(2000, flat, synth::identity(), b);
  ifit_result r;
  ASSERT_EQ(fit(synth::samples(t, 2000, kNoise, rng), IFIT_MODEL_AXIS, &r), IFIT_OK);
  EXPECT_EQ(r.branch, IFIT_BRANCH_FROBENIUS);
  EXPECT_LT(errors(r, t).a, 2e-3);
}

// ---- auto ----------------------------------------------------------------

TEST(FitAuto, PicksTheModelTheDataSupport) {
  const double noise = 0.005;
  Rng rng(400);
  const double b[3] = {-3000, 4000, 1000};
  const double round[3] = {1, 1, 1}, aligned[3] = {1.3, 1, 0.8}, rotated[3] = {1.4, 1, 0.8};
  struct Case {
    const char *what;
    Truth t;
    Pattern p;
    ifit_model expect;
    uint8_t reason;
  } cases[] = {
      {"sphere", synth::make_truth(3000, round, synth::identity(), b), Pattern::kSphere, IFIT_MODEL_SPHERE, IFIT_REASON_BIC},
      {"axis", synth::make_truth(3000, aligned, synth::identity(), b), Pattern::kSphere, IFIT_MODEL_AXIS, IFIT_REASON_BIC},
      {"full", synth::make_truth(3000, rotated, synth::random_rotation(rng), b), Pattern::kSphere, IFIT_MODEL_FULL, IFIT_REASON_BIC},
      {"yaw", synth::make_truth(3000, aligned, synth::identity(), b), Pattern::kYaw, IFIT_MODEL_PLANAR, IFIT_REASON_COPLANAR},
  };
  for (const Case &c : cases) {
    for (int rep = 0; rep < 5; rep++) {
      SCOPED_TRACE(std::string(c.what) + " " + std::to_string(rep));
      ifit_result r;
      ASSERT_EQ(fit(synth::samples(c.t, 2000, noise, rng, c.p), IFIT_MODEL_AUTO, &r), IFIT_OK);
      EXPECT_EQ(r.model, c.expect);
      EXPECT_EQ(r.reason, c.reason);
      if (c.reason == IFIT_REASON_BIC) {
        // the three residuals are reported, and richer models never fit worse by much
        for (float x : r.model_residual) EXPECT_GT(x, 0.0f);
        EXPECT_FLOAT_EQ(r.model_residual[r.model - 1], r.residual_rms);
      }
    }
  }
}

// ---- sign, apply, residual ---------------------------------------------------

TEST(FitSign, QuadricSignDoesNotMatter) {
  // v and -v are the same quadric: identical calibrations.
  const float v[IFIT_NV] = {1.2f, 0.03f, 0.9f, -0.02f, 0.05f, 1.1f, 0.1f, -0.2f, 0.05f, -0.8f};
  float neg[IFIT_NV];
  for (int i = 0; i < IFIT_NV; i++) neg[i] = -v[i];
  ifit_quadric qa, qb;
  ASSERT_EQ(ifit_quadric_eig(v, 3, &qa), IFIT_OK);
  ASSERT_EQ(ifit_quadric_eig(neg, 3, &qb), IFIT_OK);
  ifit_result ra{}, rb{};
  float sa, sb;
  ASSERT_EQ(ifit_quadric_calibrate(&qa, kNoCentre, 0, &ra, &sa), IFIT_OK);
  ASSERT_EQ(ifit_quadric_calibrate(&qb, kNoCentre, 0, &rb, &sb), IFIT_OK);
  for (int i = 0; i < 9; i++) EXPECT_EQ(ra.a_inv[i], rb.a_inv[i]);
  for (int i = 0; i < 3; i++) EXPECT_EQ(ra.b[i], rb.b[i]);
  EXPECT_EQ(ra.field, rb.field);
  EXPECT_GT(sa, 0.0f);
  EXPECT_TRUE(positive_definite(ra.a_inv));
}

TEST(FitSign, EveryFitIsPositiveDefiniteWithPositiveField) {
  for (int seed = 0; seed < 40; seed++) {
    Rng rng(500 + seed);
    const Truth t = random_truth(rng, true, false);
    const std::vector<Sample> v = synth::samples(t, 500, rng.range(0.001, 0.01), rng);
    for (ifit_model m : {IFIT_MODEL_SPHERE, IFIT_MODEL_AXIS, IFIT_MODEL_FULL, IFIT_MODEL_AUTO}) {
      ifit_result r;
      if (fit(v, m, &r) != IFIT_OK) continue;
      EXPECT_TRUE(positive_definite(r.a_inv)) << seed;
      EXPECT_GT(r.field, 0.0f);
      for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) EXPECT_EQ(r.a_inv[i * 3 + j], r.a_inv[j * 3 + i]);
    }
  }
}

TEST(FitApply, MapsTheSamplesOntoTheUnitSphere) {
  Rng rng(600);
  const Truth t = random_truth(rng, true, false);
  const std::vector<Sample> v = synth::samples(t, 2000, kNoise, rng);
  ifit_result r;
  ASSERT_EQ(fit(v, IFIT_MODEL_FULL, &r), IFIT_OK);
  double sum2 = 0;
  for (const Sample &s : v) {
    const float m[3] = {static_cast<float>(s.x), static_cast<float>(s.y), static_cast<float>(s.z)};
    float h[3];
    ASSERT_EQ(ifit_apply(&r, m, h), IFIT_OK);
    const double len = std::sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
    EXPECT_NEAR(len, 1.0, 6 * kNoise);
    sum2 += (len * len - 1) * (len * len - 1) / 4;
  }
  // residual_rms is the RMS of (|h|^2 - 1) / 2 over the same samples
  EXPECT_NEAR(std::sqrt(sum2 / v.size()), r.residual_rms, 0.02 * r.residual_rms);
  const float bad[3] = {NAN, 0, 0};
  float h[3];
  EXPECT_EQ(ifit_apply(&r, bad, h), IFIT_E_BAD_ARG);
  EXPECT_EQ(h[0], 0.0f);
}

// ---- the seed recording (real LSM303D data, tutorial's published answer) ----

TEST(FitSeed, FullReproducesThePublishedLiGriffithsSolution) {
  FILE *f = std::fopen("../shared/data/lsm303d-seed-3000.csv", "r");
  if (f == nullptr) f = std::fopen("/work/shared/data/lsm303d-seed-3000.csv", "r");
  if (f == nullptr) GTEST_SKIP() << "seed recording not found";
  std::vector<Sample> v;
  int c[9];
  while (std::fscanf(f, "%d,%d,%d,%d,%d,%d,%d,%d,%d", &c[0], &c[1], &c[2], &c[3], &c[4], &c[5], &c[6],
                     &c[7], &c[8]) == 9) {
    v.push_back({static_cast<int16_t>(c[6]), static_cast<int16_t>(c[7]), static_cast<int16_t>(c[8])});
  }
  std::fclose(f);
  ASSERT_EQ(v.size(), 3000u);
  ifit_result r;
  ASSERT_EQ(fit(v, IFIT_MODEL_FULL, &r), IFIT_OK);
  EXPECT_EQ(r.branch, IFIT_BRANCH_LG);
  // published (tutorial, inputs in mgauss = 0.080 x counts)
  const double a_pub[9] = {2.06423128e-03, -1.04778851e-04, -1.09416190e-06, -1.04778851e-04, 1.91693168e-03,
                           1.79409312e-05, -1.09416190e-06, 1.79409312e-05, 1.99819154e-03};
  const double b_pub[3] = {80.51340236, 37.08931099, 105.6731885};
  double da = 0, na = 0, db = 0;
  for (int i = 0; i < 9; i++) {
    const double a = r.a_inv[i] / 0.080;  // 1/count -> 1/mgauss
    da += (a - a_pub[i]) * (a - a_pub[i]);
    na += a_pub[i] * a_pub[i];
  }
  for (int i = 0; i < 3; i++) db += (r.b[i] * 0.080 - b_pub[i]) * (r.b[i] * 0.080 - b_pub[i]);
  const double field_mg = r.field * 0.080;
  EXPECT_LT(std::sqrt(da / na), 1e-4);
  EXPECT_LT(std::sqrt(db) / field_mg, 1e-4);
}

// ---- lent scratch ------------------------------------------------------------

// ifit_fit_work gives ifit_fit's result bit for bit on every model (and on
// failures), and really uses the scratch it is lent: exactly
// IFIT_FIT_WORK_BYTES on the heap, so ASan reports any byte past it. (That
// it keeps no buffer of that size on its own stack is measured on the AVR:
// make test-avr-core runs test/test_fit/avr/work_check.c.)
TEST(FitWork, LentScratchGivesTheSameResultsBitForBit) {
  Rng rng(77);
  const double b[3] = {-3000, 4000, 1000}, round[3] = {1, 1, 1}, rotated[3] = {1.4, 1, 0.8},
               flat[3] = {3, 3, 1};
  const struct {
    Truth t;
    Pattern p;
    int n;
  } sets[] = {
      {synth::make_truth(3000, round, synth::identity(), b), Pattern::kSphere, 600},
      {synth::make_truth(3000, rotated, synth::random_rotation(rng), b), Pattern::kSphere, 600},
      {synth::make_truth(2000, flat, synth::random_rotation(rng), b), Pattern::kSphere, 600},
      {synth::make_truth(3000, rotated, synth::identity(), b), Pattern::kYaw, 600},
      {synth::make_truth(3000, rotated, synth::identity(), b), Pattern::kSphere, 12},  // too few for most
  };
  for (const auto &s : sets) {
    const ifit_moments m = moments_of(synth::samples(s.t, s.n, kNoise, rng, s.p));
    for (ifit_model model = 0; model <= IFIT_MODEL_COUNT; model++) {
      SCOPED_TRACE(std::to_string(s.n) + " samples, model " + std::to_string(model));
      std::vector<uint8_t> work(IFIT_FIT_WORK_BYTES, 0xA5);
      ifit_result lent, own;
      std::memset(&lent, 0x5A, sizeof lent);
      std::memset(&own, 0xC3, sizeof own);
      const ifit_status st = ifit_fit_work(&m, model, &lent, work.data());
      EXPECT_EQ(st, ifit_fit(&m, model, &own));
      EXPECT_EQ(st, lent.status);
      EXPECT_EQ(std::memcmp(&lent, &own, sizeof lent), 0);
      expect_clean(lent);
      if (model < IFIT_MODEL_COUNT) {
        // the centred moments went into the scratch (n and the centre first)
        EXPECT_NE(std::count(work.begin(), work.end(), 0xA5), IFIT_FIT_WORK_BYTES);
      }
    }
  }
}

TEST(FitWork, NoScratchIsABadArgument) {
  const ifit_moments m = moments_of(std::vector<Sample>(30, Sample{1, 2, 3}));
  ifit_result r;
  std::memset(&r, 0x5A, sizeof r);
  EXPECT_EQ(ifit_fit_work(&m, IFIT_MODEL_FULL, &r, nullptr), IFIT_E_BAD_ARG);
  EXPECT_EQ(r.status, IFIT_E_BAD_ARG);
  EXPECT_EQ(r.n, 30u);
  expect_clean(r);
  EXPECT_EQ(ifit_fit_work(&m, IFIT_MODEL_FULL, nullptr, nullptr), IFIT_E_BAD_ARG);
}

// ---- predicted error ------------------------------------------------------------

namespace {

// The worst angle, degrees, between a true field direction u and its
// calibration A_inv (A u + b_true - b), over 2,000 directions.
double worst_direction_deg(const ifit_result &r, const Truth &t, Rng &rng) {
  double worst = 0;
  for (int k = 0; k < 2000; k++) {
    double u[3], m[3], h[3];
    synth::direction(rng, Pattern::kSphere, u);
    for (int i = 0; i < 3; i++) {
      m[i] = t.b[i] - r.b[i];
      for (int j = 0; j < 3; j++) m[i] += t.a.m[i][j] * u[j];
    }
    double dot = 0, hh = 0;
    for (int i = 0; i < 3; i++) {
      h[i] = 0;
      for (int j = 0; j < 3; j++) h[i] += r.a_inv[i * 3 + j] * m[j];
      dot += h[i] * u[i];
      hh += h[i] * h[i];
    }
    worst = std::fmax(worst, std::acos(std::fmin(1.0, dot / std::sqrt(hh))) * 180 / M_PI);
  }
  return worst;
}

double median(std::vector<double> x) {
  std::sort(x.begin(), x.end());
  return x[x.size() / 2];
}

}  // namespace

TEST(FitPredictedError, IsAboutTheErrorOfTheFit) {
  // Over 15 noisy data sets each, the median worst-direction error against
  // the median prediction: close on the whole sphere; on a band of +-30
  // degrees about the equator (low noise, where the plain fit's bias is
  // small) within the wider factor partial coverage allows (docs/MODELS.md,
  // "Predicted error": here the prediction runs high), and per unit of
  // noise far above the sphere's.
  Rng rng(910);
  const double s[3] = {1.3, 1, 0.8}, b[3] = {2000, -1500, 500};
  const Truth t = synth::make_truth(3000, s, synth::random_rotation(rng), b);
  struct Case {
    const char *what;
    bool band;
    double noise, lo, hi;
  } cases[] = {{"sphere", false, 0.005, 0.7, 1.5}, {"band", true, 0.001, 0.25, 2.0}};
  double pred_of[2] = {0, 0};
  for (int c = 0; c < 2; c++) {
    SCOPED_TRACE(cases[c].what);
    std::vector<double> err, pred;
    for (int rep = 0; rep < 15; rep++) {
      const auto v = synth::samples(t, 1000, cases[c].noise, rng,
                                    cases[c].band ? Pattern::kBand : Pattern::kSphere);
      ifit_result r;
      ASSERT_EQ(fit(v, IFIT_MODEL_FULL, &r), IFIT_OK);
      err.push_back(worst_direction_deg(r, t, rng));
      pred.push_back(r.error_deg);
    }
    const double ratio = median(err) / median(pred);
    EXPECT_GT(ratio, cases[c].lo) << median(err) << " vs " << median(pred);
    EXPECT_LT(ratio, cases[c].hi) << median(err) << " vs " << median(pred);
    pred_of[c] = median(pred);
  }
  // per unit of noise the band predicts more than twice the sphere's error
  EXPECT_GT(pred_of[1] / 0.001, 2 * pred_of[0] / 0.005);
}

TEST(FitPredictedError, FallsAsTheSquareRootOfTheSamplesAndGrowsWithTheNoise) {
  Rng rng(911);
  const double s[3] = {1.2, 1, 0.9}, b[3] = {-800, 300, 4000};
  const Truth t = synth::make_truth(2500, s, synth::random_rotation(rng), b);
  for (ifit_model model : {IFIT_MODEL_SPHERE, IFIT_MODEL_AXIS, IFIT_MODEL_FULL}) {
    SCOPED_TRACE(model);
    ifit_result few, many, noisy;
    ASSERT_EQ(fit(synth::samples(t, 1000, 0.004, rng), model, &few), IFIT_OK);
    ASSERT_EQ(fit(synth::samples(t, 4000, 0.004, rng), model, &many), IFIT_OK);
    ASSERT_EQ(fit(synth::samples(t, 1000, 0.012, rng), model, &noisy), IFIT_OK);
    EXPECT_NEAR(many.error_deg / few.error_deg, 0.5, 0.12);
    // 3x the noise: about 3x for full; the simpler models' residual is mostly
    // their misfit of the ellipsoid, which the noise does not change
    if (model == IFIT_MODEL_FULL) {
      EXPECT_NEAR(noisy.error_deg / few.error_deg, 3.0, 0.6);
    }
  }
}

TEST(FitPredictedError, NoiseFreeIsNearZeroAFailureZeroAndAutoKeepsItsModels) {
  Rng rng(912);
  const double s[3] = {1.4, 1, 0.8}, b[3] = {100, 200, -300};
  const Truth t = synth::make_truth(3000, s, synth::random_rotation(rng), b);
  ifit_result r;
  ASSERT_EQ(fit(synth::samples(t, 500, 0.0, rng), IFIT_MODEL_FULL, &r), IFIT_OK);
  EXPECT_GE(r.error_deg, 0.0f);
  EXPECT_LT(r.error_deg, 0.05f);  // the rounding to counts alone
  ASSERT_NE(fit(synth::samples(t, 500, 0.003, rng, Pattern::kYaw), IFIT_MODEL_FULL, &r), IFIT_OK);
  EXPECT_EQ(r.error_deg, 0.0f);
  // auto's error is that of the model it chose, solved alone: the same
  // number where both took the same branch, else (auto's Frobenius answer
  // against the named model's Li-Griffiths one) about the same
  const double round[3] = {1, 1, 1};
  for (const Truth &u : {t, synth::make_truth(3000, round, synth::identity(), b)}) {
    const auto v = synth::samples(u, 800, 0.004, rng);
    ifit_result a, alone;
    ASSERT_EQ(fit(v, IFIT_MODEL_AUTO, &a), IFIT_OK);
    ASSERT_EQ(fit(v, static_cast<ifit_model>(a.model), &alone), IFIT_OK);
    EXPECT_GT(a.error_deg, 0.0f);
    if (a.branch == alone.branch) {
      EXPECT_EQ(a.error_deg, alone.error_deg) << int(a.model);
    } else {
      EXPECT_NEAR(a.error_deg, alone.error_deg, 0.05f * alone.error_deg) << int(a.model);
    }
  }
}

TEST(FitAuto, TakesTheFrobeniusAnswerAndRemovesMostOfTheNoiseBias) {
  // docs/MODELS.md, "auto": on a round-ish ellipsoid (inside the k = 4 set)
  // `full` by name is the tutorial's k = 4 fit; auto's `full` is the
  // Frobenius one, solved again on moments corrected for the noise its
  // residual implies. With many noisy samples (bias, not variance) k = 4
  // keeps its bias, the Frobenius answer alone about half of it (0.52 of
  // k = 4's error here), the corrected one little.
  Rng rng(921);
  const double s[3] = {1.5, 1.2, 1}, b[3] = {-900, 400, 1600};
  const Truth t = synth::make_truth(3000, s, synth::random_rotation(rng), b);
  std::vector<double> by_name, by_auto;
  for (int rep = 0; rep < 5; rep++) {
    SCOPED_TRACE(rep);
    const auto v = synth::samples(t, 20000, 0.03, rng);
    ifit_result named, chosen;
    ASSERT_EQ(fit(v, IFIT_MODEL_FULL, &named), IFIT_OK);
    ASSERT_EQ(fit(v, IFIT_MODEL_AUTO, &chosen), IFIT_OK);
    EXPECT_EQ(named.branch, IFIT_BRANCH_LG);
    ASSERT_EQ(chosen.model, IFIT_MODEL_FULL);
    EXPECT_EQ(chosen.branch, IFIT_BRANCH_FROBENIUS);
    // what auto chose by: the plain fit's residual, which the model's own is
    EXPECT_EQ(chosen.residual_rms, chosen.model_residual[IFIT_MODEL_FULL - 1]);
    EXPECT_GT(chosen.error_deg, 0.0f);
    by_name.push_back(worst_direction_deg(named, t, rng));
    by_auto.push_back(worst_direction_deg(chosen, t, rng));
  }
  EXPECT_LT(median(by_auto), 0.45 * median(by_name))
      << median(by_auto) << " vs " << median(by_name);
}

// Auto's fit says when its residual implies more noise than a sensor makes
// (the per-axis variance 3 residual^2 / ||A_inv||_F^2 above 0.05^2 of the
// samples' mean square distance from their centre: spikes, a changing
// field), so the device refuses it; ALS's build says it of its own bound
// (test_als). The running estimate and named models make no such estimate.
TEST(FitAuto, SaysWhenTheSpreadIsMoreThanNoise) {
  Rng rng(66);
  const double s[3] = {1.3, 1.0, 0.8}, b[3] = {700, -300, 1500};
  const Truth t = synth::make_truth(3000, s, synth::random_rotation(rng), b);
  ifit_result r;
  const ifit_moments wild = moments_of(synth::samples(t, 3000, 0.10, rng));
  ASSERT_EQ(ifit_fit(&wild, IFIT_MODEL_AUTO, &r), IFIT_OK);
  EXPECT_EQ(r.noise_rejected, 1);
  ASSERT_EQ(ifit_fit_estimate(&wild, IFIT_MODEL_AUTO, &r), IFIT_OK);
  EXPECT_EQ(r.noise_rejected, 0);
#if !IFIT_ALS
  ASSERT_EQ(ifit_fit(&wild, IFIT_MODEL_FULL, &r), IFIT_OK);
  EXPECT_EQ(r.noise_rejected, 0);
#endif
  const ifit_moments calm = moments_of(synth::samples(t, 3000, 0.03, rng));
  ASSERT_EQ(ifit_fit(&calm, IFIT_MODEL_AUTO, &r), IFIT_OK);
  EXPECT_EQ(r.noise_rejected, 0);
}
