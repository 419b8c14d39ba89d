// The C++ API of lib/ironfit (IronfitCal.h) on a RAM store: load the
// record, apply it to raw samples, heading. It wraps the C API, so these
// check the wrapping (units, full-scale rescale, empty store), not the math
// (test_record, test_fit, test_heading do that).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "IronfitCal.h"

namespace {

constexpr double kPi = 3.14159265358979323846;

// EEPROM emulator: 1,024 erased bytes.
struct Ram {
  std::vector<uint8_t> mem = std::vector<uint8_t>(1024, 0xFF);
  static uint8_t read(void *ctx, uint16_t a) { return static_cast<Ram *>(ctx)->mem[a]; }
  static void write(void *ctx, uint16_t a, uint8_t v) { static_cast<Ram *>(ctx)->mem[a] = v; }
  ifit_rec_store store(uint16_t base = 0) {
    return ifit_rec_store{read, write, this, base, static_cast<uint16_t>(mem.size() - base)};
  }
};

// A calibration with axis scales s (product 1) and hard iron b, at +-2
// gauss: A = field diag(s), A_inv = A^-1, raw = b + A h for a unit h.
constexpr float kField = 5000.0f;  // counts: 400 mgauss at 0.080 mgauss/count
const float kScale[3] = {1.25f, 0.8f, 1.0f};
const float kB[3] = {1200.0f, -800.0f, 300.0f};

ifit_record make_record() {
  ifit_record r;
  std::memset(&r, 0, sizeof r);
  r.model = IFIT_MODEL_AXIS;
  r.source = IFIT_REC_SRC_HOST;
  r.full_scale_gauss = 2;
  for (int i = 0; i < 3; i++) {
    r.a_inv[4 * i] = 1.0f / (kField * kScale[i]);
    r.b[i] = kB[i];
  }
  r.field = kField;
  r.residual_rms = 0.01f;
  r.coverage = 0.9f;
  r.n = 600;
  return r;
}

// Raw counts at `gauss` full scale of the unit field direction h.
void raw_of(const double h[3], uint8_t gauss, int16_t raw[3]) {
  const double sens2 = ifit_rec_mgauss_per_count(2), sens = ifit_rec_mgauss_per_count(gauss);
  for (int i = 0; i < 3; i++) {
    const double m2 = kB[i] + kField * kScale[i] * h[i];  // counts at 2 gauss
    raw[i] = static_cast<int16_t>(std::lround(m2 * sens2 / sens));
  }
}

// Body-frame field of a flat board whose +x points at heading `deg`
// (docs/CSV.md: z up; north has body components (cos, sin) in x, y), with a
// dip of 60 degrees below the horizontal.
void field_at(double deg, double h[3]) {
  const double t = deg * kPi / 180.0, dip = 60.0 * kPi / 180.0;
  h[0] = std::cos(dip) * std::cos(t);
  h[1] = std::cos(dip) * std::sin(t);
  h[2] = -std::sin(dip);
}

ifit_rec_status save(const ifit_rec_store &st, const ifit_record &r) {
  return ifit_rec_save(&st, &r);
}

// make_record() saved to ram and loaded into cal, as a sketch gets it: both worked?
bool stored_cal(Ram &ram, ironfit::Calibration &cal) {
  return save(ram.store(), make_record()) == IFIT_REC_OK && cal.load(ram.store()) == IFIT_REC_OK;
}

const int16_t kFlat[3] = {0, 0, 16384};  // +1 g up at +-2 g

TEST(LibApi, EmptyStoreIsNone) {
  Ram ram;
  ironfit::Calibration cal;
  EXPECT_EQ(cal.load(ram.store()), IFIT_REC_E_NONE);
  EXPECT_FALSE(cal.loaded());
  EXPECT_STREQ(ironfit::statusName(IFIT_REC_E_NONE), "none");
  const int16_t raw[3] = {100, 200, 300};
  float h[3] = {1, 1, 1};
  EXPECT_FALSE(cal.apply(raw, 2, h));
  EXPECT_EQ(h[0], 0.0f);
  EXPECT_EQ(h[1], 0.0f);
  EXPECT_EQ(h[2], 0.0f);
  EXPECT_EQ(cal.fieldMicrotesla(), 0.0f);
}

TEST(LibApi, LoadsWhatWasSaved) {
  Ram ram;
  const ifit_record r = make_record();
  ASSERT_EQ(save(ram.store(), r), IFIT_REC_OK);
  ASSERT_EQ(save(ram.store(), r), IFIT_REC_OK);  // same: nothing written
  ironfit::Calibration cal;
  ASSERT_EQ(cal.load(ram.store()), IFIT_REC_OK);
  EXPECT_TRUE(cal.loaded());
  EXPECT_EQ(cal.record().model, IFIT_MODEL_AXIS);
  EXPECT_EQ(cal.record().full_scale_gauss, 2);
  EXPECT_EQ(std::memcmp(cal.record().a_inv, r.a_inv, sizeof r.a_inv), 0);
  EXPECT_EQ(std::memcmp(cal.record().b, r.b, sizeof r.b), 0);
  EXPECT_NEAR(cal.fieldMicrotesla(), 40.0f, 1e-4f);  // 5000 counts x 0.080 mgauss
}

TEST(LibApi, LoadsAtAnotherBase) {
  Ram ram;
  const ifit_record r = make_record();
  ASSERT_EQ(save(ram.store(512), r), IFIT_REC_OK);
  ironfit::Calibration cal;
  EXPECT_EQ(cal.load(ram.store(0)), IFIT_REC_E_NONE);
  EXPECT_EQ(cal.load(ram.store(512)), IFIT_REC_OK);
}

TEST(LibApi, ApplyPutsRawOnTheUnitSphere) {
  Ram ram;
  ironfit::Calibration cal;
  ASSERT_TRUE(stored_cal(ram, cal));
  for (double deg = 0; deg < 360; deg += 15) {
    double want[3];
    field_at(deg, want);
    int16_t raw[3];
    raw_of(want, 2, raw);
    float h[3];
    ASSERT_TRUE(cal.apply(raw, h));
    for (int i = 0; i < 3; i++) EXPECT_NEAR(h[i], want[i], 2e-4) << deg;  // counts rounding
    // The same numbers as the C API it wraps.
    ifit_result res;
    ifit_rec_to_result(&cal.record(), &res);
    const float m[3] = {float(raw[0]), float(raw[1]), float(raw[2])};
    float hc[3];
    ASSERT_EQ(ifit_apply(&res, m, hc), IFIT_OK);
    EXPECT_EQ(std::memcmp(h, hc, sizeof h), 0);
  }
}

TEST(LibApi, ApplyRescalesAnotherFullScale) {
  Ram ram;
  ironfit::Calibration cal;
  ASSERT_TRUE(stored_cal(ram, cal));
  double want[3];
  field_at(123.0, want);
  for (uint8_t gauss : {2, 4, 8, 12}) {
    int16_t raw[3];
    raw_of(want, gauss, raw);
    float h[3];
    ASSERT_TRUE(cal.apply(raw, gauss, h));
    // One count at 12 gauss is 6 counts at 2: that rounding, relative to 5000.
    for (int i = 0; i < 3; i++) EXPECT_NEAR(h[i], want[i], 2e-3) << int(gauss);
  }
  int16_t raw[3];
  raw_of(want, 2, raw);
  float h[3];
  EXPECT_FALSE(cal.apply(raw, 3, h));  // no such full scale
  EXPECT_EQ(h[0], 0.0f);
}

TEST(LibApi, HeadingOfTheCalibratedVector) {
  Ram ram;
  ironfit::Calibration cal;
  ASSERT_TRUE(stored_cal(ram, cal));
  for (double deg = 0; deg < 360; deg += 7.5) {
    double want[3];
    field_at(deg, want);
    int16_t raw[3];
    raw_of(want, 2, raw);
    float h[3];
    ASSERT_TRUE(cal.apply(raw, h));
    ironfit::Attitude att;
    ASSERT_EQ(ironfit::heading(h, kFlat, att), IFIT_HEADING_OK);
    double err = std::fabs(att.heading_deg - deg);
    err = std::fmin(err, 360.0 - err);
    EXPECT_LT(err, 0.05) << deg;
    EXPECT_NEAR(att.pitch_deg, 0.0f, 1e-4f);
    EXPECT_NEAR(att.roll_deg, 0.0f, 1e-4f);
    // The wrapper is ifit_heading on the accelerometer's counts as floats.
    ifit_attitude c;
    const float a[3] = {0.0f, 0.0f, 16384.0f};
    ASSERT_EQ(ifit_heading(h, a, &c), IFIT_HEADING_OK);
    EXPECT_EQ(std::memcmp(&att, &c, sizeof c), 0);
  }
  const int16_t none[3] = {0, 0, 0};
  float h[3] = {1, 0, 0};
  ironfit::Attitude att;
  EXPECT_EQ(ironfit::heading(h, none, att), IFIT_HEADING_E_NO_GRAVITY);
}

}  // namespace
