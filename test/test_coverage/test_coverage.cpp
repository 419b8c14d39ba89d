// Direction bins (docs/MODELS.md): band and sector edges, poles, the zero
// vector, agreement with an asin / atan2 formulation away from the edges,
// counts and the planar fraction.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>

#include "ironfit.h"

namespace {

uint8_t bin(float x, float y, float z) {
  const float h[3] = {x, y, z};
  return ifit_cov_bin(h);
}

uint8_t band(float x, float y, float z) { return bin(x, y, z) / IFIT_COV_SECTORS; }
uint8_t sector(float x, float y, float z) { return bin(x, y, z) % IFIT_COV_SECTORS; }

// The specification's formulation, in double.
int reference_bin(double x, double y, double z) {
  const double t = z / std::sqrt(x * x + y * y + z * z);
  int b = static_cast<int>(std::floor((t + 1) * 3));
  if (b > 5) b = 5;
  double deg = std::atan2(y, x) * 180 / M_PI;
  if (deg < 0) deg += 360;
  int s = static_cast<int>(std::floor(deg / 30));
  if (s > 11) s = 11;
  return 12 * b + s;
}

}  // namespace

TEST(Coverage, ZeroNullAndNonFiniteHaveNoBin) {
  EXPECT_EQ(bin(0, 0, 0), IFIT_COV_NO_BIN);
  EXPECT_EQ(bin(-0.0f, 0, -0.0f), IFIT_COV_NO_BIN);
  EXPECT_EQ(ifit_cov_bin(nullptr), IFIT_COV_NO_BIN);
  EXPECT_EQ(bin(NAN, 0, 1), IFIT_COV_NO_BIN);
  EXPECT_EQ(bin(0, INFINITY, 1), IFIT_COV_NO_BIN);
  ifit_cov c;
  ifit_cov_init(&c);
  const float zero[3] = {0, 0, 0};
  EXPECT_EQ(ifit_cov_add(&c, zero), IFIT_COV_NO_BIN);
  EXPECT_EQ(ifit_cov_count(&c), 0);
  const float up[3] = {0, 0, 1};
  EXPECT_EQ(ifit_cov_add(nullptr, up), IFIT_COV_NO_BIN);
  EXPECT_EQ(ifit_cov_count(nullptr), 0);
  EXPECT_EQ(ifit_cov_sector_count(nullptr), 0);
  EXPECT_EQ(ifit_cov_fraction(nullptr, IFIT_MODEL_FULL), 0.0f);
  ifit_cov_init(nullptr);  // must not crash
}

TEST(Coverage, Poles) {
  EXPECT_EQ(bin(0, 0, 1), 60);  // z/|h| = 1 belongs to band 5; x = y = 0 is sector 0
  EXPECT_EQ(bin(0, 0, -1), 0);  // z/|h| = -1 is band 0
  EXPECT_EQ(bin(0, 0, 1e30f), 60);
  EXPECT_EQ(bin(0, 0, -1e-30f), 0);
}

TEST(Coverage, BandEdgesBelongToTheUpperBand) {
  // (2, 2, 1) has |h| = 3 exactly: z/|h| = 1/3; (1, 2, 2): 2/3.
  EXPECT_EQ(band(2, 2, 1), 4);
  EXPECT_EQ(band(2, 2, -1), 2);   // -1/3
  EXPECT_EQ(band(1, 2, 2), 5);    // 2/3
  EXPECT_EQ(band(1, 2, -2), 1);   // -2/3
  EXPECT_EQ(band(1, 0, 0), 3);    // 0
  EXPECT_EQ(band(1, 0, -0.0f), 3);
  // just below / above each edge
  EXPECT_EQ(band(2, 2, 0.9999f), 3);
  EXPECT_EQ(band(2, 2, 1.0001f), 4);
  EXPECT_EQ(band(2, 2, -0.9999f), 2);
  EXPECT_EQ(band(2, 2, -1.0001f), 1);
  EXPECT_EQ(band(1, 2, 1.9999f), 4);
  EXPECT_EQ(band(1, 2, 2.0001f), 5);
  EXPECT_EQ(band(1, 2, -1.9999f), 1);
  EXPECT_EQ(band(1, 2, -2.0001f), 0);
  EXPECT_EQ(band(1, 0, -1e-6f), 2);
  // scale never matters: exact powers of two, and extreme magnitudes
  for (float s : {1e-30f, 0.125f, 1.0f, 3.0f, 1e20f, 1.5e38f}) {
    EXPECT_EQ(band(2 * s, 2 * s, s), 4) << s;
    EXPECT_EQ(band(s, 2 * s, -2 * s), 1) << s;
  }
}

TEST(Coverage, SectorEdgesOnTheAxes) {
  EXPECT_EQ(sector(1, 0, 0), 0);    // 0 degrees
  EXPECT_EQ(sector(0, 1, 0), 3);    // 90
  EXPECT_EQ(sector(-1, 0, 0), 6);   // 180
  EXPECT_EQ(sector(-1, -0.0f, 0), 6);
  EXPECT_EQ(sector(0, -1, 0), 9);   // 270
  EXPECT_EQ(sector(1, -1e-7f, 0), 11);  // just below 360
  EXPECT_EQ(sector(1, 1e-7f, 0), 0);
  EXPECT_EQ(sector(-1e-7f, 1, 0), 3);
  EXPECT_EQ(sector(1e-7f, 1, 0), 2);
  EXPECT_EQ(sector(0, 0, 5), 0);    // x = y = 0
}

TEST(Coverage, SectorEdgesAtThirtyDegreeSteps) {
  // Half a milli-degree either side of every edge k * 30 degrees.
  for (int k = 0; k < 12; k++) {
    for (double d : {-5e-4, 5e-4}) {
      const double a = (30.0 * k + d) * M_PI / 180;
      const int expect = d > 0 ? k : (k + 11) % 12;
      EXPECT_EQ(sector(static_cast<float>(std::cos(a)), static_cast<float>(std::sin(a)), 0.3f), expect)
          << "edge " << 30 * k << " offset " << d;
    }
  }
}

TEST(Coverage, AgreesWithTheAtan2FormulationAwayFromEdges) {
  uint64_t s = 42;
  int checked = 0;
  for (int i = 0; i < 200000; i++) {
    double v[3];
    for (double &x : v) {
      s = s * 6364136223846793005ull + 1442695040888963407ull;
      x = static_cast<double>(s >> 11) / 9007199254740992.0 * 2 - 1;
    }
    const double r = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    const double t = v[2] / r, deg = std::atan2(v[1], v[0]) * 180 / M_PI;
    // skip directions within 1e-4 of an edge, where float rounding may decide
    const double tb = (t + 1) * 3, ts = (deg < 0 ? deg + 360 : deg) / 30;
    if (std::fabs(tb - std::round(tb)) < 1e-4 || std::fabs(ts - std::round(ts)) < 1e-4) continue;
    const float h[3] = {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
    ASSERT_EQ(ifit_cov_bin(h), reference_bin(h[0], h[1], h[2])) << v[0] << " " << v[1] << " " << v[2];
    checked++;
  }
  EXPECT_GT(checked, 190000);
}

// The engine's entry for whole numbers gives ifit_cov_add's bin, edges and
// the zero vector included (it only skips the power-of-two scaling).
TEST(Coverage, CountsEntryMatchesTheFloatOne) {
  uint64_t s = 7;
  const int32_t edges[][3] = {{0, 0, 0},       {1, 0, 0},      {0, 0, -1},     {3, 4, 0},
                              {-65535, 0, 0},  {0, 65535, 1},  {2, 2, 1},      {2, 2, -1},
                              {1, 1, 4},       {65535, -65535, 65535}, {-1, 0, 0}, {0, -7, 0},
                              {2147483647, -2147483647 - 1, 12345}};
  for (int i = 0; i < 100000 + static_cast<int>(sizeof edges / sizeof edges[0]); i++) {
    int32_t h[3];
    if (i < static_cast<int>(sizeof edges / sizeof edges[0])) {
      for (int k = 0; k < 3; k++) h[k] = edges[i][k];
    } else {
      for (int32_t &x : h) {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        // mostly counts about a centre (|x| < 65536), a few small ones on the edges
        x = static_cast<int32_t>(s >> 47) - 65536;
        if ((s >> 20) % 4 == 0) x %= 4;
      }
    }
    const float f[3] = {static_cast<float>(h[0]), static_cast<float>(h[1]), static_cast<float>(h[2])};
    ifit_cov a, b;
    ifit_cov_init(&a);
    ifit_cov_init(&b);
    ASSERT_EQ(ifit_cov_add_counts(&a, h), ifit_cov_add(&b, f)) << h[0] << " " << h[1] << " " << h[2];
    ASSERT_EQ(0, std::memcmp(a.bits, b.bits, sizeof a.bits));
  }
  const int32_t up[3] = {0, 0, 5};
  EXPECT_EQ(ifit_cov_add_counts(nullptr, up), IFIT_COV_NO_BIN);
}

TEST(Coverage, EveryBinIsReachableAtItsCentre) {
  for (int b = 0; b < 6; b++) {
    for (int j = 0; j < 12; j++) {
      const double t = -1 + (b + 0.5) / 3, a = (30.0 * j + 15) * M_PI / 180;
      const double c = std::sqrt(1 - t * t);
      EXPECT_EQ(bin(static_cast<float>(c * std::cos(a)), static_cast<float>(c * std::sin(a)), static_cast<float>(t)),
                12 * b + j);
    }
  }
}

TEST(Coverage, CountsSectorsAndFractions) {
  ifit_cov c;
  ifit_cov_init(&c);
  EXPECT_EQ(ifit_cov_count(&c), 0);
  EXPECT_EQ(ifit_cov_fraction(&c, IFIT_MODEL_FULL), 0.0f);
  // the same bin twice counts once
  const float a[3] = {1, 0.1f, 0.05f};
  EXPECT_EQ(ifit_cov_add(&c, a), 36);
  EXPECT_EQ(ifit_cov_add(&c, a), 36);
  EXPECT_EQ(ifit_cov_count(&c), 1);
  // the same sector in another band: two bins, one sector
  const float b[3] = {1, 0.1f, 5};
  EXPECT_EQ(ifit_cov_add(&c, b), 60);
  EXPECT_EQ(ifit_cov_count(&c), 2);
  EXPECT_EQ(ifit_cov_sector_count(&c), 1);
  // a level circle: 12 sectors of one band
  ifit_cov yaw;
  ifit_cov_init(&yaw);
  for (int k = 0; k < 360; k += 5) {
    const float h[3] = {static_cast<float>(std::cos(k * M_PI / 180)), static_cast<float>(std::sin(k * M_PI / 180)), 0.1f};
    ifit_cov_add(&yaw, h);
  }
  EXPECT_EQ(ifit_cov_count(&yaw), 12);
  EXPECT_EQ(ifit_cov_sector_count(&yaw), 12);
  EXPECT_FLOAT_EQ(ifit_cov_fraction(&yaw, IFIT_MODEL_PLANAR), 1.0f);
  EXPECT_FLOAT_EQ(ifit_cov_fraction(&yaw, IFIT_MODEL_FULL), 12.0f / 72.0f);
  // half the sectors
  ifit_cov half;
  ifit_cov_init(&half);
  for (int k = 0; k < 180; k += 10) {
    const float h[3] = {static_cast<float>(std::cos((k + 1) * M_PI / 180)), static_cast<float>(std::sin((k + 1) * M_PI / 180)), 0};
    ifit_cov_add(&half, h);
  }
  EXPECT_FLOAT_EQ(ifit_cov_fraction(&half, IFIT_MODEL_PLANAR), 0.5f);
  // all 72
  ifit_cov all;
  ifit_cov_init(&all);
  for (int bn = 0; bn < 6; bn++)
    for (int j = 0; j < 12; j++) {
      const double t = -1 + (bn + 0.5) / 3, ang = (30.0 * j + 15) * M_PI / 180, r = std::sqrt(1 - t * t);
      const float h[3] = {static_cast<float>(r * std::cos(ang)), static_cast<float>(r * std::sin(ang)), static_cast<float>(t)};
      ifit_cov_add(&all, h);
    }
  EXPECT_EQ(ifit_cov_count(&all), IFIT_COV_BINS);
  EXPECT_FLOAT_EQ(ifit_cov_fraction(&all, IFIT_MODEL_AUTO), 1.0f);
}
