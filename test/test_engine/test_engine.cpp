// ifit_engine: every transition (legal and refused), intake rules, the
// running coverage estimate, the turn hint, and a full calibration.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <algorithm>
#include <cstring>
#include <random>
#include <string>

#include "../test_device/board_harness.h"
#include "ifit_engine.h"
#include "ironfit.h"

using board::make_samples;
using board::make_truth;
using board::Sample;

namespace {

const double kCentre[3] = {420.0, -310.0, 150.0};

void feed(ifit_engine *e, const std::vector<Sample> &v) {
  for (size_t i = 0; i < v.size(); i++) {
    ASSERT_EQ(ifit_engine_add(e, v[i].x, v[i].y, v[i].z, 0), IFIT_ENG_OK) << "sample " << i;
  }
}

// Scratch the solve borrows (ifit_engine_stop), as the device lends its idle line buffer.
void *work() {
  static float w[IFIT_FIT_WORK_BYTES / sizeof(float)];
  std::memset(w, 0xA5, sizeof w);  // its bytes must not matter
  return w;
}

bool same_engine(const ifit_engine &a, const ifit_engine &b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

}  // namespace

TEST(EngineStates, NamesAreFrozen) {
  EXPECT_EQ(IFIT_ENG_IDLE, 0);
  EXPECT_EQ(IFIT_ENG_COLLECTING, 1);
  EXPECT_EQ(IFIT_ENG_DONE, 2);
  EXPECT_EQ(IFIT_ENG_FAILED, 3);
  EXPECT_STREQ(ifit_engine_state_name(IFIT_ENG_IDLE), "idle");
  EXPECT_STREQ(ifit_engine_state_name(IFIT_ENG_COLLECTING), "collecting");
  EXPECT_STREQ(ifit_engine_state_name(IFIT_ENG_DONE), "done");
  EXPECT_STREQ(ifit_engine_state_name(IFIT_ENG_FAILED), "failed");
  EXPECT_STREQ(ifit_engine_state_name(4), "unknown");
  const char *hints[] = {"-", "+x", "-x", "+y", "-y", "+z", "-z"};
  for (uint8_t h = 0; h <= IFIT_ENG_HINT_NZ; h++) EXPECT_STREQ(ifit_engine_hint_name(h), hints[h]);
  EXPECT_STREQ(ifit_engine_hint_name(99), "-");
}

TEST(EngineStates, IdleRefusesIntakeAndStop) {
  ifit_engine e;
  ifit_engine_init(&e);
  EXPECT_EQ(e.state, IFIT_ENG_IDLE);
  const ifit_engine before = e;
  ifit_result r;
  std::memset(&r, 0x5A, sizeof r);
  EXPECT_EQ(ifit_engine_add(&e, 1, 2, 3, 0), IFIT_ENG_E_NOT_COLLECTING);
  EXPECT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_E_NOT_COLLECTING);
  EXPECT_TRUE(same_engine(e, before));
  EXPECT_EQ(reinterpret_cast<uint8_t *>(&r)[0], 0x5A);  // untouched
}

TEST(EngineStates, StartWhileCollectingIsBusyAndChangesNothing) {
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 100, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  ASSERT_EQ(ifit_engine_add(&e, 5, 6, 7, 0), IFIT_ENG_OK);
  const ifit_engine before = e;
  EXPECT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_E_BUSY);
  EXPECT_TRUE(same_engine(e, before));
}

TEST(EngineStates, BadArgumentsChangeNothing) {
  ifit_engine e;
  ifit_engine_init(&e);
  const ifit_engine before = e;
  EXPECT_EQ(ifit_engine_start(&e, IFIT_MODEL_COUNT, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_E_BAD_ARG);
  EXPECT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, 2), IFIT_ENG_E_BAD_ARG);
  EXPECT_TRUE(same_engine(e, before));
  EXPECT_EQ(ifit_engine_start(nullptr, IFIT_MODEL_FULL, 0, 0), IFIT_ENG_E_BAD_ARG);
  EXPECT_EQ(ifit_engine_add(nullptr, 0, 0, 0, 0), IFIT_ENG_E_BAD_ARG);
  EXPECT_EQ(ifit_engine_stop(&e, nullptr, work()), IFIT_ENG_E_BAD_ARG);
  ifit_engine_init(nullptr);  // ignored
  ifit_engine_progress(nullptr, nullptr);
}

TEST(EngineStates, StopSolvesToDoneThenAgainToFailedAndBack) {
  ifit_engine e;
  ifit_engine_init(&e);
  const auto truth = make_truth(2000.0, 1.0, kCentre);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
  feed(&e, make_samples(truth, 400, 1.0, 1));
  ifit_result r;
  ASSERT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_OK);
  EXPECT_EQ(r.status, IFIT_OK);
  EXPECT_EQ(e.state, IFIT_ENG_DONE);
  EXPECT_EQ(e.result_model, IFIT_MODEL_FULL);
  EXPECT_EQ(e.residual, r.residual_rms);
  EXPECT_EQ(e.mom.n, 400 - IFIT_ENG_WARM_UP_N);  // sums kept after stop (less the warm-up)
  // done -> stop again: refused
  EXPECT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_E_NOT_COLLECTING);
  EXPECT_EQ(ifit_engine_add(&e, 1, 1, 1, 0), IFIT_ENG_E_NOT_COLLECTING);
  // done -> collecting -> failed (too few)
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  EXPECT_EQ(e.mom.n, 0);  // previous sums discarded
  feed(&e, make_samples(truth, 5, 1.0, 2));
  ASSERT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_OK);
  EXPECT_EQ(r.status, IFIT_E_TOO_FEW);
  EXPECT_EQ(e.state, IFIT_ENG_FAILED);
  EXPECT_EQ(e.result_model, IFIT_MODEL_FULL);  // the requested one: the fit failed
  EXPECT_LT(e.residual, 0.0f);
  ifit_eng_progress p;
  ifit_engine_progress(&e, &p);
  EXPECT_EQ(p.n, 5);
  EXPECT_EQ(p.state, IFIT_ENG_FAILED);
  EXPECT_EQ(p.model, IFIT_MODEL_FULL);
  // failed -> collecting
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  EXPECT_EQ(e.state, IFIT_ENG_COLLECTING);
}

TEST(EngineIntake, SaturatedSamplesNeverEnterTheSums) {
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_AUTO, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
  EXPECT_EQ(ifit_engine_add(&e, 32767, 0, 0, 1), IFIT_ENG_SKIPPED);
  EXPECT_EQ(e.mom.n, 0);
  EXPECT_EQ(ifit_engine_add(&e, 1, 2, 3, 0), IFIT_ENG_OK);
  EXPECT_EQ(e.mom.n, 1);
  ifit_i96 v;
  ifit_mom_get(&e.mom, 1, &v);  // sum of x
  EXPECT_EQ(v.w[0], 1u);
}

TEST(EngineIntake, TargetCountEndsIntake) {
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 3, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  EXPECT_EQ(ifit_engine_add(&e, 1, 0, 0, 0), IFIT_ENG_OK);
  EXPECT_EQ(ifit_engine_add(&e, 0, 1, 0, 0), IFIT_ENG_OK);
  EXPECT_EQ(ifit_engine_add(&e, 0, 0, 1, 0), IFIT_ENG_TARGET);
  EXPECT_EQ(ifit_engine_add(&e, 9, 9, 9, 0), IFIT_ENG_TARGET);  // not taken
  EXPECT_EQ(ifit_engine_add(&e, 9, 9, 9, 1), IFIT_ENG_TARGET);
  EXPECT_EQ(e.mom.n, 3);
  EXPECT_EQ(e.state, IFIT_ENG_COLLECTING);  // the owner stops it
}

TEST(EngineIntake, FullSumsEndIntakeInsteadOfOverflowing) {
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  const auto truth = make_truth(1500.0, 0.0, kCentre);
  const auto v = make_samples(truth, 1000, 2.0, 3);
  ifit_eng_status st = IFIT_ENG_OK;
  uint32_t i = 0;
  for (; i < IFIT_MOM_MAX_N && st == IFIT_ENG_OK; i++) {
    const Sample &s = v[i % v.size()];
    st = ifit_engine_add(&e, s.x, s.y, s.z, 0);
  }
  EXPECT_EQ(st, IFIT_ENG_TARGET);
  EXPECT_EQ(i, IFIT_MOM_MAX_N);
  EXPECT_EQ(e.mom.n, IFIT_MOM_MAX_N);
  EXPECT_EQ(ifit_engine_add(&e, 1, 1, 1, 0), IFIT_ENG_TARGET);
  ifit_result r;
  ASSERT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_OK);
  EXPECT_EQ(r.status, IFIT_OK);  // never overflow: the sums refused nothing
  EXPECT_NEAR(r.field, 1500.0, 2.0);
}

TEST(EngineFit, RecoversTheTruthFromDistortedSamples) {
  const auto truth = make_truth(2200.0, 1.5, kCentre);
  for (uint8_t model : {IFIT_MODEL_FULL, IFIT_MODEL_AUTO}) {
    ifit_engine e;
    ifit_engine_init(&e);
    ASSERT_EQ(ifit_engine_start(&e, model, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
    feed(&e, make_samples(truth, 3000, 1.5, 4));
    ifit_result r;
    ASSERT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_OK);
    ASSERT_EQ(r.status, IFIT_OK);
    EXPECT_EQ(r.model, IFIT_MODEL_FULL);  // auto: the soft iron is real
    for (int i = 0; i < 3; i++) {
      EXPECT_NEAR(r.b[i], truth.b[i], 1.0);
      for (int j = 0; j < 3; j++) {
        EXPECT_NEAR(r.a_inv[i * 3 + j], truth.a_inv[i][j], 2e-3 / truth.field);
      }
    }
    EXPECT_NEAR(r.field, truth.field, 2.0);
    EXPECT_LT(r.residual_rms, 2e-3f);
    EXPECT_GT(r.coverage, 0.95f);  // uniform directions: nearly every bin
  }
}

TEST(EngineCoverage, NoAnchorBeforeTheFirstEstimate) {
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_AUTO, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  const auto v = make_samples(make_truth(2000.0, 0.5, kCentre), 64, 1.0, 5);
  ifit_eng_progress p;
  for (uint32_t i = 0; i + 1 < IFIT_ENG_ESTIMATE_EVERY; i++) {
    ASSERT_EQ(ifit_engine_add(&e, v[i].x, v[i].y, v[i].z, 0), IFIT_ENG_OK);
  }
  ifit_engine_progress(&e, &p);
  EXPECT_EQ(p.coverage, 0.0f);
  EXPECT_LT(p.residual, 0.0f);
  EXPECT_EQ(p.hint, IFIT_ENG_HINT_NONE);
  ASSERT_EQ(ifit_engine_add(&e, v[31].x, v[31].y, v[31].z, 0), IFIT_ENG_OK);
  ifit_engine_progress(&e, &p);
  EXPECT_NE(e.anchor_r, 0);
  EXPECT_GE(p.residual, 0.0f);
  EXPECT_NEAR(e.anchor_r, 2000.0, 200.0);
  for (int i = 0; i < 3; i++) EXPECT_NEAR(e.anchor_c[i], kCentre[i], 200.0);
}

TEST(EngineCoverage, HalfSphereGivesAboutHalfAndPointsAtTheMissingHalf) {
  // Directions with h_z > 0 only (the board never turned over): about half
  // the bins, and the hint says the field should point along -z.
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  feed(&e, make_samples(make_truth(2000.0, 0.0, kCentre), 4000, 1.0, 6, 0.0));
  ifit_eng_progress p;
  ifit_engine_progress(&e, &p);
  EXPECT_NEAR(p.coverage, 0.5f, 0.03f);
  EXPECT_EQ(p.hint, IFIT_ENG_HINT_NZ);
  EXPECT_LT(p.residual, 2e-3f);
}

TEST(EngineCoverage, HintFollowsTheEmptySide) {
  // Samples on the +x half only: the empty bins lie towards -x.
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  const auto truth = make_truth(2000.0, 0.0, kCentre);
  auto all = make_samples(truth, 8000, 1.0, 7);
  for (const Sample &s : all) {
    if (s.x - kCentre[0] > 0.0) {
      ASSERT_EQ(ifit_engine_add(&e, s.x, s.y, s.z, 0), IFIT_ENG_OK);
    }
  }
  ifit_eng_progress p;
  ifit_engine_progress(&e, &p);
  EXPECT_EQ(p.hint, IFIT_ENG_HINT_NX);
  EXPECT_LT(p.coverage, 0.62f);
  // Complete it: every bin, no hint.
  for (const Sample &s : all) ASSERT_EQ(ifit_engine_add(&e, s.x, s.y, s.z, 0), IFIT_ENG_OK);
  ifit_engine_progress(&e, &p);
  EXPECT_EQ(p.coverage, 1.0f);
  EXPECT_EQ(p.hint, IFIT_ENG_HINT_NONE);
}

TEST(EngineCoverage, AMovedCentreClearsTheBins) {
  // Fully covered around one centre, then the hard iron jumps (a magnet is
  // added): once the estimate has moved past half the radius from where the
  // bins were cleared they start over, so the coverage figure drops and
  // rebuilds.
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  feed(&e, make_samples(make_truth(2000.0, 0.0, kCentre), 2000, 1.0, 8));
  ifit_eng_progress p;
  ifit_engine_progress(&e, &p);
  EXPECT_EQ(p.coverage, 1.0f);
  const int16_t old_anchor[3] = {e.anchor_c[0], e.anchor_c[1], e.anchor_c[2]};
  const double moved[3] = {kCentre[0] + 3000.0, kCentre[1], kCentre[2]};
  const auto after = make_samples(make_truth(2000.0, 0.0, moved), 6000, 1.0, 9);
  float lowest = 1.0f;
  for (const Sample &s : after) {
    ASSERT_EQ(ifit_engine_add(&e, s.x, s.y, s.z, 0), IFIT_ENG_OK);
    ifit_engine_progress(&e, &p);
    lowest = std::min(lowest, p.coverage);
  }
  EXPECT_LT(lowest, 0.5f);
  EXPECT_NE(e.anchor_c[0], old_anchor[0]);
}

// A board turned in one slow sweep: fwstack's Fibonacci spiral, the field
// direction going from +z to -z in order, on fwstack's soft iron (semi-axes
// 5200, 6100, 4700 counts) and hard iron: samples from..to-1 of `rows`, and
// after each the progress figures.
std::vector<ifit_eng_progress> sweep(ifit_engine *e, int rows, int from, int to) {
  const double scale[3] = {5200.0, 6100.0, 4700.0}, offset[3] = {350.0, -820.0, 140.0};
  const double golden = 3.14159265358979 * (3.0 - std::sqrt(5.0));
  std::vector<ifit_eng_progress> out;
  for (int i = from; i < to; i++) {
    const double z = 1.0 - 2.0 * (i + 0.5) / rows, r = std::sqrt(1.0 - z * z);
    const double u[3] = {r * std::cos(golden * i), r * std::sin(golden * i), z};
    int16_t m[3];
    for (int k = 0; k < 3; k++) m[k] = static_cast<int16_t>(std::lround(offset[k] + scale[k] * u[k]));
    EXPECT_EQ(ifit_engine_add(e, m[0], m[1], m[2], 0), IFIT_ENG_OK);
    ifit_eng_progress p;
    ifit_engine_progress(e, &p);
    out.push_back(p);
  }
  return out;
}

TEST(EngineCoverage, ASlowSweepKeepsItsBins) {
  // While only the upper part of the ellipsoid is seen the sphere estimate
  // lies well below its centre (by about 0.3 of the radius); as the sweep
  // goes on it moves up, each move of the binning centre coming with new
  // directions, so the drift point follows it: the bins are kept, the figure
  // only grows and ends at every bin. (Clearing at each move of the binning
  // centre left 0.17 to 0.44 of a whole sweep.)
  for (const int rows : {400, 2000}) {
    SCOPED_TRACE(rows);
    ifit_engine e;
    ifit_engine_init(&e);
    ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
    const int first_n = static_cast<int>(IFIT_ENG_ESTIMATE_EVERY);
    auto p = sweep(&e, rows, 0, first_n);  // up to the first estimate
    EXPECT_GT(std::abs(e.anchor_c[2] - 140), 1000);  // it is far off in z
    const auto rest = sweep(&e, rows, first_n, rows);
    p.insert(p.end(), rest.begin(), rest.end());
    EXPECT_LE(std::abs(e.anchor_c[2] - 140), e.anchor_r / 8);  // the binning centre followed
    for (int k = 0; k < 3; k++) EXPECT_EQ(e.drift_c[k], e.anchor_c[k]);  // and so did the drift point
    for (size_t i = IFIT_ENG_ESTIMATE_EVERY; i < p.size(); i++) {
      EXPECT_GE(p[i].coverage, p[i - 1].coverage) << i;
    }
    EXPECT_GE(p[rows * 4 / 5 - 1].coverage, 0.66f);  // 80 % of the sphere swept
    EXPECT_EQ(p[rows - 1].coverage, 1.0f);
    EXPECT_EQ(p[rows - 1].hint, IFIT_ENG_HINT_NONE);
  }
}

TEST(EngineCoverage, ASweepWhoseFirstEstimateIsFarOffKeepsItsBins) {
  // The board tipped over about y while it turns about x (a turn every 20
  // samples, the field going from +x to -x over 1000), soft iron 6100, 4700,
  // 5200 counts: the first estimate, from a ring near +x, is 2100 counts off
  // with a radius of 4000 (5300 true). The estimate walks more than half that
  // radius, but always with new directions: no clear, every bin at the end.
  // (Counting the drift from the first estimate cleared the bins near the end:
  // 0.06.)
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
  const double scale[3] = {6100.0, 4700.0, 5200.0}, offset[3] = {350.0, -820.0, 140.0};
  float prev = 0.0f;
  for (int i = 0; i < 1000; i++) {
    const double x = 1.0 - 2.0 * (i + 0.5) / 1000, r = std::sqrt(1.0 - x * x);
    const double a = 2.0 * 3.14159265358979 * i / 20;
    const double u[3] = {x, r * std::cos(a), r * std::sin(a)};
    int16_t m[3];
    for (int k = 0; k < 3; k++) m[k] = static_cast<int16_t>(std::lround(offset[k] + scale[k] * u[k]));
    ASSERT_EQ(ifit_engine_add(&e, m[0], m[1], m[2], 0), IFIT_ENG_OK);
    ifit_eng_progress p;
    ifit_engine_progress(&e, &p);
    EXPECT_GE(p.coverage, prev) << i;
    prev = p.coverage;
    if (i == static_cast<int>(IFIT_ENG_ESTIMATE_EVERY) - 1) {
      EXPECT_GT(std::abs(e.anchor_c[0] - 350), 1500);
      EXPECT_LT(e.anchor_r, 4500);
    }
  }
  EXPECT_EQ(prev, 1.0f);
  EXPECT_LT(std::abs(e.anchor_c[0] - 350), 700);
}

TEST(EngineCoverage, AJumpInSmallStepsClearsTheBins) {
  // A hard-iron jump of one radius once every bin is hit: the estimate of
  // the growing sums walks there, and the binning centre follows in steps of
  // about 1/8 of the radius that keep the bins. No new directions come with
  // those steps, so the drift point stays; once the walk from it adds up
  // past half the radius the bins start over.
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  feed(&e, make_samples(make_truth(2000.0, 0.0, kCentre), 2000, 1.0, 11));
  ifit_eng_progress p;
  ifit_engine_progress(&e, &p);
  ASSERT_EQ(p.coverage, 1.0f);
  const int16_t start = e.anchor_c[0];
  const double moved[3] = {kCentre[0] + 2000.0, kCentre[1], kCentre[2]};
  int16_t last = e.anchor_c[0];
  int largest_step = 0, kept_moves = 0, clears = 0;
  float prev = p.coverage;
  for (const Sample &s : make_samples(make_truth(2000.0, 0.0, moved), 10000, 1.0, 12)) {
    ASSERT_EQ(ifit_engine_add(&e, s.x, s.y, s.z, 0), IFIT_ENG_OK);
    ifit_engine_progress(&e, &p);
    if (p.coverage < prev) {
      clears++;
    } else if (e.anchor_c[0] != last && clears == 0) {
      kept_moves++;  // a move that kept the bins
    }
    largest_step = std::max(largest_step, std::abs(e.anchor_c[0] - last));
    last = e.anchor_c[0];
    prev = p.coverage;
  }
  EXPECT_LT(largest_step, 1000);  // no single move is half the radius
  EXPECT_GE(kept_moves, 2);
  EXPECT_EQ(clears, 1);
  EXPECT_GT(e.drift_c[0] - start, 1000);
  EXPECT_EQ(p.coverage, 1.0f);  // rebuilt around the new centre
}

TEST(EngineCoverage, ARadiusDriftClearsTheBins) {
  // The same centre, the field twice as strong (a full-scale mix-up, a
  // magnet close by): the estimate's radius grows past 1.5 times the one at
  // the drift point, and the bins start over.
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  feed(&e, make_samples(make_truth(2000.0, 0.0, kCentre), 2000, 1.0, 13));
  ASSERT_NEAR(e.anchor_r, 2000, 20);
  const auto after = make_samples(make_truth(4000.0, 0.0, kCentre), 6000, 1.0, 14);
  float lowest = 1.0f;
  for (const Sample &s : after) {
    ASSERT_EQ(ifit_engine_add(&e, s.x, s.y, s.z, 0), IFIT_ENG_OK);
    ifit_eng_progress p;
    ifit_engine_progress(&e, &p);
    lowest = std::min(lowest, p.coverage);
  }
  EXPECT_LT(lowest, 0.5f);
  EXPECT_GT(e.anchor_r, 3000);
  for (int i = 0; i < 3; i++) EXPECT_NEAR(e.drift_c[i], kCentre[i], 250.0);
}

TEST(EngineCoverage, SmallMovesKeepTheBins) {
  // Noise moves the estimate a little at every update: the anchor stays and
  // the coverage only grows.
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  const auto v = make_samples(make_truth(2000.0, 1.0, kCentre), 3000, 20.0, 10);
  float prev = 0.0f;
  int anchor_changes = 0;
  uint16_t last_r = 0;
  for (size_t i = 0; i < v.size(); i++) {
    ASSERT_EQ(ifit_engine_add(&e, v[i].x, v[i].y, v[i].z, 0), IFIT_ENG_OK);
    if (e.anchor_r != last_r) anchor_changes++, last_r = e.anchor_r;
    ifit_eng_progress p;
    ifit_engine_progress(&e, &p);
    if (i > 300) {
      EXPECT_GE(p.coverage, prev) << i;
    }
    prev = p.coverage;
  }
  EXPECT_LE(anchor_changes, 4);
}

TEST(EngineCoverage, PlanarCollectionCountsSectors) {
  // A board turned about z only: the planar model, azimuth sectors.
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_AUTO, 0, IFIT_ENG_SRC_HOST), IFIT_ENG_OK);
  for (int i = 0; i < 600; i++) {
    const double a = i * 0.0523;  // 3 degrees a sample, 5 turns
    ASSERT_EQ(ifit_engine_add(&e, static_cast<int16_t>(400 + 1800 * std::cos(a)),
                              static_cast<int16_t>(-300 + 1500 * std::sin(a)), -900, 0),
              IFIT_ENG_OK);
  }
  ifit_eng_progress p;
  ifit_engine_progress(&e, &p);
  EXPECT_EQ(e.anchor_model, IFIT_MODEL_PLANAR);
  EXPECT_EQ(p.coverage, 1.0f);
  EXPECT_EQ(p.hint, IFIT_ENG_HINT_NONE);
  ifit_result r;
  ASSERT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_OK);
  ASSERT_EQ(r.status, IFIT_OK);
  EXPECT_EQ(r.model, IFIT_MODEL_PLANAR);
  EXPECT_EQ(r.coverage, 1.0f);
}

// ---- the outlier gate (sensor collections) ------------------------------------------

namespace {

// Samples of `truth` with every 100th one a spike: the field plus 1..3 times it in a
// random direction (the accuracy suite's outliers); spike[i] says which.
std::vector<Sample> with_spikes(const board::Truth &truth, int n, unsigned seed,
                                std::vector<bool> *spike) {
  auto v = make_samples(truth, n, 1.0, seed);
  std::mt19937 rng(seed + 1000);
  std::uniform_real_distribution<double> size(1.0, 3.0);
  std::normal_distribution<double> g(0.0, 1.0);
  spike->assign(v.size(), false);
  for (size_t i = 50; i < v.size(); i += 100) {
    double d[3] = {g(rng), g(rng), g(rng)};
    const double k = size(rng) * truth.field / std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    v[i] = {static_cast<int16_t>(v[i].x + std::lround(k * d[0])),
            static_cast<int16_t>(v[i].y + std::lround(k * d[1])),
            static_cast<int16_t>(v[i].z + std::lround(k * d[2]))};
    (*spike)[i] = true;
  }
  return v;
}

// Worst error over the truth's directions of A_inv (m - b), degrees.
double worst_deg(const ifit_result &r, const board::Truth &t) {
  double worst = 0.0;
  for (int k = 0; k < 200; k++) {
    const double z = -1.0 + (k + 0.5) / 100.0, p = k * 2.39996, s = std::sqrt(1.0 - z * z);
    const double h[3] = {s * std::cos(p), s * std::sin(p), z};
    double got[3] = {0, 0, 0};
    for (int i = 0; i < 3; i++) {
      double m = t.b[i] - r.b[i];
      for (int j = 0; j < 3; j++) m += t.a[i][j] * h[j];
      for (int j = 0; j < 3; j++) got[j] += r.a_inv[j * 3 + i] * m;
    }
    const double dot = got[0] * h[0] + got[1] * h[1] + got[2] * h[2];
    const double n = std::sqrt(got[0] * got[0] + got[1] * got[1] + got[2] * got[2]);
    worst = std::max(worst, std::acos(std::min(1.0, dot / n)) * 180.0 / 3.14159265358979);
  }
  return worst;
}

}  // namespace

TEST(EngineGate, SpikesStayOutOfASensorCollectionsSums) {
  const auto truth = make_truth(2200.0, 1.5, kCentre);
  std::vector<bool> spike;
  const auto v = with_spikes(truth, 3000, 21, &spike);
  ifit_result res[2];
  for (uint8_t source : {IFIT_ENG_SRC_SENSOR, IFIT_ENG_SRC_HOST}) {
    ifit_engine e;
    ifit_engine_init(&e);
    ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, source), IFIT_ENG_OK);
    int gated = 0, spikes_gated = 0;
    for (size_t i = 0; i < v.size(); i++) {
      const ifit_eng_status st = ifit_engine_add(&e, v[i].x, v[i].y, v[i].z, 0);
      ASSERT_TRUE(st == IFIT_ENG_OK || st == IFIT_ENG_GATED) << i;
      gated += st == IFIT_ENG_GATED;
      spikes_gated += st == IFIT_ENG_GATED && spike[i];
    }
    const size_t warm_up = source == IFIT_ENG_SRC_SENSOR ? IFIT_ENG_WARM_UP_N : 0;
    EXPECT_EQ(e.mom.n, v.size() - warm_up - gated);
    ifit_eng_progress p;
    ifit_engine_progress(&e, &p);
    EXPECT_EQ(p.gated, gated);  // what `p` lines and `cal status` report
    if (source == IFIT_ENG_SRC_SENSOR) {
      EXPECT_EQ(gated, spikes_gated);  // no clean sample lost
      EXPECT_GE(spikes_gated, 15);     // of 30 spikes: those within the band stay
    } else {
      EXPECT_EQ(gated, 0);  // a host collection takes every sample (verification)
    }
    ASSERT_EQ(ifit_engine_stop(&e, &res[source], work()), IFIT_ENG_OK);
    ASSERT_EQ(res[source].status, IFIT_OK);
  }
  const double gated_deg = worst_deg(res[IFIT_ENG_SRC_SENSOR], truth);
  const double all_deg = worst_deg(res[IFIT_ENG_SRC_HOST], truth);
  EXPECT_LT(gated_deg, 1.5);
  EXPECT_LT(gated_deg * 4.0, all_deg);  // the spikes cost the ungated fit several degrees
}

TEST(EngineGate, AnElongatedEllipsoidLosesNoSample) {
  // Axis ratio 3 (3:3:1): the data span 0.4..1.2 anchor radii, inside the band.
  board::Truth t{};
  const double axes[3] = {3000.0, 3000.0, 1000.0};
  for (int i = 0; i < 3; i++) t.a[i][i] = axes[i], t.b[i] = kCentre[i];
  for (unsigned seed : {31u, 32u}) {
    ifit_engine e;
    ifit_engine_init(&e);
    ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
    feed(&e, make_samples(t, 4000, 3.0, seed));
    EXPECT_EQ(e.mom.n, 4000 - IFIT_ENG_WARM_UP_N);  // every sample after the warm-up
  }
}

TEST(EngineGate, SpikesOnAnElongatedEllipsoid) {
  // 3:3:1, every 100th sample a spike: the sphere band spans the whole shell
  // (0.4..1.2 radii) and passes the spikes that land within it; the ellipsoid
  // anchor's band about |h| = 1 keeps them out (ifit_engine.h, "Outlier gate").
  board::Truth t{};
  const double axes[3] = {3000.0, 3000.0, 1000.0};
  for (int i = 0; i < 3; i++) t.a[i][i] = axes[i], t.b[i] = kCentre[i];
  t.field = 2080.0;  // det(A)^(1/3), counts
  for (unsigned seed : {51u, 52u}) {
    std::vector<bool> spike;
    const auto v = with_spikes(t, 4000, seed, &spike);
    ifit_engine e;
    ifit_engine_init(&e);
    ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
    int spikes = 0, leaked = 0, clean_gated = 0;
    for (size_t i = 0; i < v.size(); i++) {
      const size_t before = e.mom.n;
      const ifit_eng_status st = ifit_engine_add(&e, v[i].x, v[i].y, v[i].z, 0);
      spikes += spike[i];
      leaked += spike[i] && e.mom.n == before + 1;
      clean_gated += st == IFIT_ENG_GATED && !spike[i];
    }
    ifit_result r;
    ASSERT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_OK);
    ASSERT_EQ(r.status, IFIT_OK);
    EXPECT_EQ(spikes, 40);
    EXPECT_EQ(clean_gated, 0) << seed;  // no clean sample lost either way
#if IFIT_ENG_ELLIPSOID_GATE
    EXPECT_LE(leaked, 2) << seed;  // measured: 1 (before the first ellipsoid anchor)
    EXPECT_LT(worst_deg(r, t), 0.05) << seed;
#else
    // the limit of the sphere band, which the ellipsoid anchor lifts (measured: 18
    // leaked, 2.5 and 7.7 degrees)
    EXPECT_GE(leaked, 10) << seed;
    EXPECT_GT(worst_deg(r, t), 1.0) << seed;
#endif
  }
}

TEST(EngineGate, ASlowSweepLosesNoSample) {
  // The board turned once from +z to -z (a spiral): the first anchor comes from a
  // short arc near the pole, yet the gate takes the whole sweep.
  const auto truth = make_truth(2000.0, 1.0, kCentre);
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
  const int n = 2000;
  for (int k = 0; k < n; k++) {
    const double z = 1.0 - 2.0 * (k + 0.5) / n, p = k * 0.1, s = std::sqrt(1.0 - z * z);
    const double h[3] = {s * std::cos(p), s * std::sin(p), z};
    int16_t m[3];
    for (int i = 0; i < 3; i++) {
      double x = truth.b[i];
      for (int j = 0; j < 3; j++) x += truth.a[i][j] * h[j];
      m[i] = static_cast<int16_t>(std::lround(x));
    }
    ASSERT_EQ(ifit_engine_add(&e, m[0], m[1], m[2], 0), IFIT_ENG_OK) << k;
  }
}

TEST(EngineGate, ARunOfOutliersOpensTheGateUntilASampleFitsAgain) {
  // A run of samples far off the anchor is not a spike (a wrong early anchor, or the
  // field changed): after IFIT_ENG_GATE_RUN of them the rest are taken, and one
  // sample inside the band closes the gate again.
  const auto truth = make_truth(2000.0, 0.0, kCentre);
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
  feed(&e, make_samples(truth, 2 * IFIT_ENG_WARM_UP_N, 1.0, 41));
  ASSERT_NE(e.anchor_r, 0);
  ASSERT_EQ(e.mom.n, IFIT_ENG_WARM_UP_N);
  const int16_t far[3] = {static_cast<int16_t>(kCentre[0] + 5000), 0, 0};  // 2.5 radii out
  for (uint32_t i = 0; i < IFIT_ENG_GATE_RUN; i++) {
    EXPECT_EQ(ifit_engine_add(&e, far[0], far[1], far[2], 0), IFIT_ENG_GATED) << i;
  }
  EXPECT_EQ(ifit_engine_add(&e, far[0], far[1], far[2], 0), IFIT_ENG_OK);
  EXPECT_EQ(ifit_engine_add(&e, far[0], far[1], far[2], 0), IFIT_ENG_OK);
  EXPECT_EQ(e.mom.n, IFIT_ENG_WARM_UP_N + 2);
  const int16_t near[3] = {static_cast<int16_t>(kCentre[0] + 2000),
                           static_cast<int16_t>(kCentre[1]), static_cast<int16_t>(kCentre[2])};
  EXPECT_EQ(ifit_engine_add(&e, near[0], near[1], near[2], 0), IFIT_ENG_OK);
  EXPECT_EQ(ifit_engine_add(&e, far[0], far[1], far[2], 0), IFIT_ENG_GATED);
#if IFIT_ENG_ELLIPSOID_GATE
  // the band's edges along +x about the ellipsoid anchor: |A_inv (m - b)|^2 from
  // ell_lo2 to ell_hi2
  ASSERT_GT(e.ell_hi2, 0.0f);
  const int16_t cx = static_cast<int16_t>(std::lround(e.ell[9])),
                cy = static_cast<int16_t>(std::lround(e.ell[10])),
                cz = static_cast<int16_t>(std::lround(e.ell[11]));
  const double col = std::sqrt(e.ell[0] * e.ell[0] + e.ell[3] * e.ell[3] + e.ell[6] * e.ell[6]);
  const int r = static_cast<int>(1.0 / col), lo = static_cast<int>(std::sqrt(e.ell_lo2) / col),
            hi = static_cast<int>(std::sqrt(e.ell_hi2) / col);
#else
  // the band's edges about the anchor: gate_lo and gate_hi 64ths of its radius
  const int16_t cx = e.anchor_c[0], cy = e.anchor_c[1], cz = e.anchor_c[2];
  const int r = e.anchor_r, lo = r * e.gate_lo / 64, hi = r * e.gate_hi / 64;
#endif
  // (to 8 counts: the sphere gate compares in 4-count steps)
  EXPECT_EQ(ifit_engine_add(&e, static_cast<int16_t>(cx + lo + 8), cy, cz, 0), IFIT_ENG_OK);
  EXPECT_EQ(ifit_engine_add(&e, static_cast<int16_t>(cx + lo - 8), cy, cz, 0), IFIT_ENG_GATED);
  EXPECT_EQ(ifit_engine_add(&e, static_cast<int16_t>(cx + hi - 8), cy, cz, 0), IFIT_ENG_OK);
  EXPECT_EQ(ifit_engine_add(&e, static_cast<int16_t>(cx + hi + 8), cy, cz, 0), IFIT_ENG_GATED);
  EXPECT_LT(hi - lo, r / 2);  // a sphere with 1 count of noise: far narrower than the widest
}

TEST(EngineGate, TheBandNarrowsToTheDataAndStaysWithinTheWidest) {
  // A sphere with 1 % noise: after 1000 samples the band is the data's spread and
  // the estimate's centre (within a sixth of the radius either way), where 3:3:1
  // soft iron keeps the widest band (the data span 0.4..1.2 of its radius).
  const auto sphere = make_truth(2000.0, 0.0, kCentre);
  board::Truth flat{};
  const double axes[3] = {3000.0, 3000.0, 1000.0};
  for (int i = 0; i < 3; i++) flat.a[i][i] = axes[i], flat.b[i] = kCentre[i];
  uint8_t band[2][2];
  for (int k = 0; k < 2; k++) {
    ifit_engine e;
    ifit_engine_init(&e);
    ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_FULL, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
    feed(&e, make_samples(k == 0 ? sphere : flat, 1000, k == 0 ? 20.0 : 3.0, 61));
    band[k][0] = e.gate_lo, band[k][1] = e.gate_hi;
  }
  EXPECT_GE(band[0][0], 52);  // 0.81 of the radius
  EXPECT_LE(band[0][1], 76);  // 1.19
  EXPECT_LE(band[0][1] - band[0][0], 20);  // +-0.16
  EXPECT_EQ(band[1][0], 8);    // the widest band: 1/8 ..
  EXPECT_GE(band[1][1], 100);  // .. up to 7/4
  EXPECT_LE(band[1][1], 112);
}

TEST(EngineGate, TheWarmUpKeepsEarlySpikesOutOfTheSums) {
  // Spikes among the first samples, before any anchor: the sums start over behind
  // the gate (twice: the first anchor a spike pulled gates the next 32), so the
  // result is that of the clean samples after the warm-up. A host collection takes
  // every sample.
  const auto truth = make_truth(2000.0, 0.0, kCentre);
  auto v = make_samples(truth, 1000, 2.0, 71);
  for (int i : {5, 20}) {  // 3 and 2 field strengths out
    v[i].x = static_cast<int16_t>(v[i].x + (i == 5 ? 6000 : -4000));
  }
  for (uint8_t source : {IFIT_ENG_SRC_SENSOR, IFIT_ENG_SRC_HOST}) {
    ifit_engine e;
    ifit_engine_init(&e);
    ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_SPHERE, 0, source), IFIT_ENG_OK);
    feed(&e, v);
    EXPECT_EQ(e.mom.n, source == IFIT_ENG_SRC_SENSOR ? 1000 - IFIT_ENG_WARM_UP_N : 1000);
    ifit_result r;
    ASSERT_EQ(ifit_engine_stop(&e, &r, work()), IFIT_ENG_OK);
    ASSERT_EQ(r.status, IFIT_OK);
    if (source == IFIT_ENG_SRC_SENSOR) {
      EXPECT_LT(r.residual_rms, 0.002f);  // 2 counts of noise in 2000
    } else {
      EXPECT_GT(r.residual_rms, 0.05f);  // the spikes are in
    }
  }
}

TEST(EngineGate, AYawTurnFirstThenTiltsLosesNoSample) {
  // The board first turned level (a ring of 1,500 samples: the field at 60
  // degrees dip), then through every direction. The first estimate comes
  // when the tilts begin: it fits the ring's many samples well, but not the
  // tilts, so the band stays wide until half the directions were seen and
  // narrows only as the rest come in. Every sample is taken (a band set from
  // the sample count alone gated tilts here).
  const auto truth = make_truth(2000.0, 1.0, kCentre);
  std::mt19937 rng(81);
  std::normal_distribution<double> noise(0.0, 10.0);  // 0.5 %
  std::uniform_real_distribution<double> yaw(0.0, 2.0 * 3.14159265358979);
  std::vector<Sample> v;
  for (int i = 0; i < 1500; i++) {
    const double p = yaw(rng), h[3] = {0.5 * std::cos(p), 0.5 * std::sin(p), -0.866};
    int16_t m[3];
    for (int k = 0; k < 3; k++) {
      double x = truth.b[k] + noise(rng);
      for (int j = 0; j < 3; j++) x += truth.a[k][j] * h[j];
      m[k] = static_cast<int16_t>(std::lround(x));
    }
    v.push_back({m[0], m[1], m[2]});
  }
  const auto tilts = make_samples(truth, 1500, 10.0, 82);
  v.insert(v.end(), tilts.begin(), tilts.end());
  for (uint8_t model : {IFIT_MODEL_FULL, IFIT_MODEL_AUTO}) {
    ifit_engine e;
    ifit_engine_init(&e);
    ASSERT_EQ(ifit_engine_start(&e, model, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
    feed(&e, v);
    EXPECT_EQ(e.mom.n, v.size());  // no warm-up: no anchor by its end (the ring is coplanar)
  }
}

TEST(EngineGate, AutoDoesNotGateAgainstAPlaneFittedToAFirstTilt) {
  // The board is first tilted about one axis (the seed recording starts so): its
  // first samples lie on an arc in one plane, the sphere fit finds them coplanar and
  // auto's estimate falls back to a plane's circle, which says nothing about the
  // 3-D samples that follow. They must all be taken.
  const auto truth = make_truth(2000.0, 0.0, kCentre);
  std::mt19937 rng(51);
  std::normal_distribution<double> noise(0.0, 2.0);
  std::vector<Sample> v;
  const double tilt = 0.1745;  // the arc's plane: x-z turned 10 degrees about x
  for (int i = 0; i < 40; i++) {  // 2 degrees a sample
    const double a = i * 0.035, s = 2000 * std::sin(a);
    v.push_back({static_cast<int16_t>(std::lround(kCentre[0] + 2000 * std::cos(a) + noise(rng))),
                 static_cast<int16_t>(std::lround(kCentre[1] + s * std::sin(tilt) + noise(rng))),
                 static_cast<int16_t>(std::lround(kCentre[2] + s * std::cos(tilt) + noise(rng)))});
  }
  const auto turning = make_samples(truth, 2000, 2.0, 52);
  v.insert(v.end(), turning.begin(), turning.end());
  ifit_engine e;
  ifit_engine_init(&e);
  ASSERT_EQ(ifit_engine_start(&e, IFIT_MODEL_AUTO, 0, IFIT_ENG_SRC_SENSOR), IFIT_ENG_OK);
  for (size_t i = 0; i < v.size(); i++) {
    ASSERT_EQ(ifit_engine_add(&e, v[i].x, v[i].y, v[i].z, 0), IFIT_ENG_OK) << i;
    if (i == IFIT_ENG_ESTIMATE_EVERY - 1) {
      EXPECT_EQ(e.anchor_model, IFIT_MODEL_PLANAR);  // the fallback the gate must ignore
    }
  }
  EXPECT_EQ(e.anchor_model, IFIT_MODEL_SPHERE);
}
