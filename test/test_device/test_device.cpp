// ifit_device as the host sees it: boot, calibration through `feed` (a
// host collection: reported, never used) and through sensor samples, the
// EEPROM path (save, reboot, load, clear, failed writes), `cal set`
// validation, settings, streams, progress and sensor events.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "board_harness.h"
#include "ifit_device.h"
#include "ifit_record.h"

using namespace board;

namespace {

const double kCentre[3] = {420.0, -310.0, 150.0};

// A good calibration for `cal set`: sphere of radius 2500 counts (200
// mgauss at 2 gauss) around (100, -50, 25).
const char *kGoodSet = "cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500";

// Starts a host collection, feeds the samples, returns every line.
std::vector<std::string> feed_all(Board &b, const std::vector<Sample> &v) {
  std::vector<std::string> all;
  for (const Sample &s : v) {
    const auto l = b.cmd("feed " + std::to_string(s.x) + " " + std::to_string(s.y) + " " +
                         std::to_string(s.z));
    all.insert(all.end(), l.begin(), l.end());
  }
  return all;
}

// Feeds the samples as sensor samples (20 ms apart from t_ms on); every line.
// v behind the warm-up of a sensor collection: its first IFIT_ENG_WARM_UP_N
// samples once more in front (the engine drops the warm-up's samples once they
// found its anchor), so the sums are v's.
std::vector<Sample> warmed(const std::vector<Sample> &v) {
  std::vector<Sample> w(v.begin(), v.begin() + IFIT_ENG_WARM_UP_N);
  w.insert(w.end(), v.begin(), v.end());
  return w;
}

// A sensor collection of v's samples, 20 ms apart, and what the board printed.
std::vector<std::string> sense_all(Board &b, const std::vector<Sample> &v, uint32_t t_ms = 0) {
  for (const Sample &s : warmed(v)) b.sample(s.x, s.y, s.z, t_ms += 20);
  return b.take();
}

}  // namespace

// ---- boot ------------------------------------------------------------------

TEST(DeviceBoot, PrintsTheBootLineAndAppliesDefaults) {
  Board b;
  const auto lines = b.take();
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "! boot fw=ironfit/" IFIT_VERSION_STRING
                      " proto=1 board=uno sensor=ok cal=none addr=0x1d id=0x49");
  ASSERT_EQ(b.applied.size(), 1u);
  EXPECT_EQ(b.applied[0].mag_fs, 2);
  EXPECT_EQ(b.applied[0].mag_odr, 50);
  EXPECT_EQ(b.applied[0].accel_fs, 2);
  EXPECT_EQ(b.applied[0].autosave, 0);
  EXPECT_EQ(b.applied[0].progress, 1);
}

TEST(DeviceBoot, ReportsAMissingSensor) {
  Board b(std::vector<uint8_t>(1024, 0xFF), false);
  b.sensor = {LSM303D_E_NO_DEVICE, 0, 0};
  b.boot();
  EXPECT_EQ(last(b.take()), "! boot fw=ironfit/" IFIT_VERSION_STRING
                            " proto=1 board=uno sensor=no_device cal=none");
  EXPECT_EQ(err_code(last(b.cmd("cal start"))), "sensor");
  EXPECT_EQ(err_code(last(b.cmd("stream raw"))), "sensor");
  EXPECT_EQ(last(b.cmd("cal start host")).rfind("ok collecting", 0), 0u);  // host data needs no sensor
}

TEST(DeviceBoot, LoadsTheStoredCalibration) {
  std::vector<uint8_t> image;
  {
    Board b;
    ASSERT_EQ(last(b.cmd(kGoodSet)), "ok set");
    ASSERT_EQ(last(b.cmd("cal save")), "ok saved seq=0");
    image = b.eeprom;
  }
  Board b(image);
  EXPECT_NE(last(b.take()).find(" cal=stored"), std::string::npos);
  const auto get = b.cmd("cal get");
  const auto f = fields(get[0]);
  EXPECT_EQ(f.at("model"), "sphere");
  EXPECT_EQ(f.at("source"), "host");
  EXPECT_EQ(f.at("saved"), "yes");
  EXPECT_EQ(f.at("seq"), "0");
  // 4e-4 as a float is 3.99999990e-04 (9 digits show it)
  EXPECT_EQ(get[1], "* A_inv 3.9999999e-04 0 0 0 3.9999999e-04 0 0 0 3.9999999e-04");
  EXPECT_EQ(get[2], "* b 1e+02 -5e+01 2.5e+01");
  EXPECT_EQ(get[3], "ok");
}

TEST(DeviceBoot, StructSizeIsTheStaticRamBudget) {
  // The whole device state (the sketch keeps one ifit_device): on AVR it is
  // about 60 % smaller than here (pointers and alignment); the AVR figure is
  // printed by `make device-size`.
  EXPECT_LT(sizeof(ifit_device), 710u);
  std::printf("sizeof(ifit_device) on this host: %zu bytes (moments %zu)\n", sizeof(ifit_device),
              sizeof(ifit_moments));
}

// ---- a whole calibration through feed -------------------------------------------

TEST(DeviceCalibration, FeedRecoversTheTruthAndChangesNothing) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd(kGoodSet)), "ok set");
  ASSERT_EQ(last(b.cmd("cal save")), "ok saved seq=0");
  ASSERT_EQ(last(b.cmd("config autosave 1")), "ok autosave=1");
  const ifit_record before = b.dev.cal;
  const std::vector<uint8_t> eeprom = b.eeprom;
  const auto truth = make_truth(2400.0, 1.2, kCentre);
  ASSERT_EQ(last(b.cmd("cal start full 0 host")), "ok collecting model=full target=0 source=host");
  const auto fed = feed_all(b, make_samples(truth, 2000, 1.5, 11));
  EXPECT_EQ(finals(fed), 2000);
  EXPECT_EQ(last(fed), "ok n=2000");
  const auto st = fields(last(b.cmd("cal status")));
  EXPECT_EQ(st.at("state"), "collecting");
  EXPECT_EQ(st.at("n"), "2000");
  EXPECT_GT(std::stod(st.at("cov")), 0.9);
  EXPECT_NE(st.at("res"), "-");
  const auto stop = b.cmd("cal stop");
  ASSERT_EQ(finals(stop), 1);
  ASSERT_EQ(last(stop), "ok model=full source=host") << stop[0];
  const auto result = fields(find_line(stop, "* result "));
  EXPECT_EQ(result.at("status"), "ok");
  EXPECT_EQ(result.at("n"), "2000");
  EXPECT_EQ(result.at("branch"), "lg");
  EXPECT_EQ(result.at("reason"), "requested");
  EXPECT_NEAR(std::stod(result.at("field")), 2400.0, 2.0);
  EXPECT_NEAR(std::stod(result.at("field_uT")), 2400.0 * 0.080 * 0.1, 0.02);
  const auto a = numbers(find_line(stop, "* A_inv "), 2);
  const auto off = numbers(find_line(stop, "* b "), 2);
  ASSERT_EQ(a.size(), 9u);
  ASSERT_EQ(off.size(), 3u);
  for (int i = 0; i < 3; i++) {
    EXPECT_NEAR(off[i], truth.b[i], 1.0);
    for (int j = 0; j < 3; j++) EXPECT_NEAR(a[i * 3 + j], truth.a_inv[i][j], 2e-3 / truth.field);
  }
  // A host collection is only reported: the calibration in use, its saved
  // state and the EEPROM are as they were (autosave on and all).
  EXPECT_TRUE(same_bytes(b.dev.cal, before));
  EXPECT_EQ(b.eeprom, eeprom);
  const auto get = b.cmd("cal get");
  EXPECT_EQ(fields(get[0]).at("saved"), "yes");
  EXPECT_EQ(fields(get[0]).at("source"), "host");
  EXPECT_EQ(get[2], "* b 1e+02 -5e+01 2.5e+01");
  EXPECT_EQ(fields(last(b.cmd("cal status"))).at("state"), "done");
  EXPECT_EQ(last(b.cmd("cal sums")), "ok n=2000");  // its sums are still there
}

TEST(DeviceCalibration, SensorCollectionBecomesTheCalibrationAndStreamsInMicrotesla) {
  Board b;
  b.take();
  const auto truth = make_truth(2400.0, 1.2, kCentre);
  ASSERT_EQ(last(b.cmd("config progress 0")), "ok progress=0");
  ASSERT_EQ(last(b.cmd("cal start full")), "ok collecting model=full target=0 source=sensor");
  EXPECT_TRUE(sense_all(b, make_samples(truth, 2000, 1.5, 11)).empty());
  const auto stop = b.cmd("cal stop");
  ASSERT_EQ(finals(stop), 1);
  ASSERT_EQ(last(stop), "ok model=full saved=no") << stop[0];
  const auto result = fields(find_line(stop, "* result "));
  EXPECT_EQ(result.at("n"), "2000");
  EXPECT_NEAR(std::stod(result.at("field")), 2400.0, 2.0);
  // The same numbers in cal get (it is the calibration in use now).
  const auto get = b.cmd("cal get");
  EXPECT_EQ(get[1], find_line(stop, "* A_inv "));
  EXPECT_EQ(get[2], find_line(stop, "* b "));
  const auto active = fields(get[0]);
  EXPECT_EQ(active.at("saved"), "no");
  EXPECT_EQ(active.at("source"), "board");
  EXPECT_EQ(active.at("n"), "2000");
  EXPECT_EQ(active.at("field"), result.at("field"));
  EXPECT_EQ(active.at("res"), result.at("res"));
  EXPECT_EQ(active.at("cov"), result.at("cov"));
  EXPECT_EQ(fields(last(b.cmd("cal status"))).at("state"), "done");
  // Streamed: every sample on the true sphere has |B| = field in uT.
  ASSERT_EQ(last(b.cmd("stream cal 50")), "ok streaming kind=cal rate=50");
  const auto probe = make_samples(truth, 50, 0.0, 12);
  for (size_t i = 0; i < probe.size(); i++) b.sample(probe[i].x, probe[i].y, probe[i].z, 20 * (uint32_t)i);
  const auto s = b.take();
  ASSERT_EQ(s.size(), probe.size());
  for (const auto &line : s) {
    const auto v = numbers(line, 3);
    ASSERT_EQ(v.size(), 4u) << line;
    EXPECT_NEAR(v[3], 19.2, 0.02) << line;  // 2400 counts * 0.080 mgauss * 0.1 uT
    EXPECT_NEAR(std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), v[3], 0.002);
  }
  ASSERT_EQ(last(b.cmd("stream unit 50")), "ok streaming kind=unit rate=50");
  b.sample(probe[0].x, probe[0].y, probe[0].z, 5000);
  const auto u = numbers(last(b.take()), 3);
  EXPECT_NEAR(std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]), 1.0, 1e-3);
}

TEST(DeviceCalibration, AutoReportsTheModelResiduals) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("cal start host")), "ok collecting model=auto target=0 source=host");
  feed_all(b, make_samples(make_truth(2400.0, 0.0, kCentre), 600, 1.0, 13));
  const auto stop = b.cmd("cal stop");
  ASSERT_EQ(last(stop).rfind("ok model=", 0), 0u) << last(stop);
  const auto res = fields(find_line(stop, "* residuals "));
  ASSERT_EQ(res.size(), 3u);
  EXPECT_GT(std::stod(res.at("sphere")), 0.0);
  EXPECT_EQ(fields(find_line(stop, "* result ")).at("reason"), "bic");
}

TEST(DeviceCalibration, TargetCountEndsWithAnEventAfterTheReply) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("cal start sphere 100 host")), "ok collecting model=sphere target=100 source=host");
  const auto v = make_samples(make_truth(2000.0, 0.0, kCentre), 100, 1.0, 14);
  feed_all(b, std::vector<Sample>(v.begin(), v.end() - 1));
  const auto lines = b.cmd("feed " + std::to_string(v.back().x) + " " + std::to_string(v.back().y) +
                           " " + std::to_string(v.back().z));
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0], "ok n=100");
  EXPECT_EQ(lines[1].rfind("! cal done status=ok model=sphere n=100 ", 0), 0u) << lines[1];
  EXPECT_EQ(fields(lines[1]).at("source"), "host");
  EXPECT_EQ(fields(lines[1]).count("saved"), 0u);
  EXPECT_EQ(err_code(last(b.cmd("feed 1 2 3"))), "not_collecting");
  EXPECT_EQ(fields(last(b.cmd("cal status"))).at("state"), "done");
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("model"), "identity");  // a host collection
}

TEST(DeviceCalibration, AFailedFitChangesNothingButEndsTheCollection) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd(kGoodSet)), "ok set");
  const ifit_record before = b.dev.cal;
  ASSERT_EQ(last(b.cmd("cal start full host")).rfind("ok", 0), 0u);
  b.cmd("feed 1 2 3");
  b.cmd("feed 4 5 6");
  const auto stop = b.cmd("cal stop");
  ASSERT_EQ(stop.size(), 2u);
  EXPECT_EQ(stop[0], "* result status=too_few model=full n=2 fs=2");
  EXPECT_EQ(err_code(stop[1]), "too_few");
  EXPECT_TRUE(same_bytes(b.dev.cal, before));
  EXPECT_EQ(fields(last(b.cmd("cal status"))).at("state"), "failed");
  EXPECT_EQ(err_code(last(b.cmd("cal stop"))), "not_collecting");
  // the sums of the failed collection are still readable
  const auto sums = b.cmd("cal sums");
  EXPECT_EQ(sums[1], "* S 1 5");
  EXPECT_EQ(last(sums), "ok n=2");
}

TEST(DeviceCalibration, AnImplausibleFieldIsReportedButNotUsed) {
  // A perfect fit of a sphere of 500 counts: 40 mgauss at 2 gauss, below the
  // record's 100 mgauss limit. The numbers are printed; the calibration in
  // use stays the identity.
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("config progress 0")), "ok progress=0");
  const auto v = make_samples(make_truth(500.0, 0.0, kCentre), 200, 0.5, 15);
  ASSERT_EQ(last(b.cmd("cal start sphere")).rfind("ok", 0), 0u);
  sense_all(b, v);
  const auto stop = b.cmd("cal stop");
  EXPECT_EQ(err_code(last(stop)), "invalid_cal");
  EXPECT_EQ(words(last(stop))[2], "field");
  EXPECT_EQ(fields(find_line(stop, "* result ")).at("status"), "ok");
  EXPECT_FALSE(find_line(stop, "* A_inv ").empty());
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("model"), "identity");
  // The same collection ended by its target: one event line.
  ASSERT_EQ(last(b.cmd("cal start sphere 200")).rfind("ok", 0), 0u);
  const auto event = sense_all(b, v, 10000);
  ASSERT_EQ(event.size(), 1u);
  EXPECT_EQ(event[0].rfind("! cal failed status=invalid_cal reason=field model=sphere n=200 field=", 0),
            0u)
      << event[0];
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("model"), "identity");
  // From a host: validation is not the host's business; reported as it is.
  ASSERT_EQ(last(b.cmd("cal start sphere host")).rfind("ok", 0), 0u);
  feed_all(b, v);
  EXPECT_EQ(last(b.cmd("cal stop")), "ok model=sphere source=host");
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("model"), "identity");
}

TEST(DeviceCalibration, TooLittleCoverageIsRefusedWithTheWayToTurn) {
  // Directions only within about 45 degrees of +z (z >= 0.7): the fit is
  // printed, refused for its coverage (below IFIT_DEV_COV_MIN) with the turn
  // hint, and changes nothing, also with autosave. A full sphere passes.
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("config progress 0")), "ok progress=0");
  ASSERT_EQ(last(b.cmd("config autosave 1")), "ok autosave=1");
  const auto truth = make_truth(2400.0, 1.2, kCentre);
  const auto cap = make_samples(truth, 600, 1.5, 21, 0.7);
  ASSERT_EQ(last(b.cmd("cal start full")).rfind("ok", 0), 0u);
  sense_all(b, cap);
  const auto stop = b.cmd("cal stop");
  EXPECT_EQ(err_code(last(stop)), "invalid_cal") << last(stop);
  EXPECT_EQ(words(last(stop))[2], "coverage");
  const auto result = fields(find_line(stop, "* result "));
  EXPECT_EQ(result.at("status"), "ok");
  EXPECT_LT(std::stod(result.at("cov")), IFIT_DEV_COV_MIN);
  // the direction with the most empty bins (ifit_engine.h): any but +z, the one seen
  const std::string hint = result.at("hint");
  EXPECT_TRUE(hint == "-z" || hint == "+x" || hint == "-x" || hint == "+y" || hint == "-y") << hint;
  EXPECT_FALSE(find_line(stop, "* A_inv ").empty());
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("model"), "identity");
  EXPECT_EQ(std::count(b.eeprom.begin(), b.eeprom.end(), 0xFF), 1024);  // nothing saved
  // ended by its target: the event says the same
  ASSERT_EQ(last(b.cmd("cal start full 600")).rfind("ok", 0), 0u);
  const auto event = sense_all(b, cap, 20000);
  ASSERT_EQ(event.size(), 1u);
  EXPECT_EQ(event[0].rfind("! cal failed status=invalid_cal reason=coverage model=full n=600 ", 0), 0u)
      << event[0];
  EXPECT_EQ(fields(event[0]).at("hint"), hint);
  // a host collection of the same samples is only reported, never refused
  ASSERT_EQ(last(b.cmd("cal start full host")).rfind("ok", 0), 0u);
  feed_all(b, cap);
  EXPECT_EQ(last(b.cmd("cal stop")), "ok model=full source=host");
  // the whole sphere passes, and no hint is printed
  ASSERT_EQ(last(b.cmd("cal start full")).rfind("ok", 0), 0u);
  sense_all(b, make_samples(truth, 600, 1.5, 22), 40000);
  const auto good = b.cmd("cal stop");
  EXPECT_EQ(last(good).rfind("ok model=full saved=yes", 0), 0u) << last(good);
  EXPECT_EQ(fields(find_line(good, "* result ")).count("hint"), 0u);
}

TEST(DeviceCalibration, AFitPredictedThreeDegreesOffIsRefused) {
  // The whole sphere seen, but with 20% noise on 300 samples: the fit's
  // predicted error (perr=, degrees) is above IFIT_DEV_ERR_MAX_DEG, so it is
  // printed and refused (`uncertain`), and the calibration in use is kept;
  // the same board with 600 samples at 0.5% noise predicts a small error
  // and is used.
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("config progress 0")), "ok progress=0");
  const auto truth = make_truth(2400.0, 1.2, kCentre);
  ASSERT_EQ(last(b.cmd("cal start full")).rfind("ok", 0), 0u);
  sense_all(b, make_samples(truth, 600, 12.0, 31), 40000);
  const auto good = b.cmd("cal stop");
  ASSERT_EQ(last(good).rfind("ok model=full saved=no", 0), 0u) << last(good);
  const auto kept = fields(b.cmd("cal get")[0]);
  EXPECT_LT(std::stod(fields(find_line(good, "* result ")).at("perr")), 0.5);
  ASSERT_EQ(last(b.cmd("cal start full")).rfind("ok", 0), 0u);
  sense_all(b, make_samples(truth, 300, 500.0, 32), 40000);
  const auto stop = b.cmd("cal stop");
  EXPECT_EQ(last(stop), "err invalid_cal uncertain predicted error too large");
  const auto result = fields(find_line(stop, "* result "));
  EXPECT_EQ(result.at("status"), "ok");
  EXPECT_GE(std::stod(result.at("perr")), IFIT_DEV_ERR_MAX_DEG);
  EXPECT_GE(std::stod(result.at("cov")), IFIT_DEV_COV_MIN);
  EXPECT_EQ(result.count("hint"), 0u);
  EXPECT_EQ(fields(b.cmd("cal get")[0]), kept);
  // ended by its target: the event line says the same
  ASSERT_EQ(last(b.cmd("cal start full 300")).rfind("ok", 0), 0u);
  const auto event = sense_all(b, make_samples(truth, 300, 500.0, 32), 40000);
  ASSERT_EQ(event.size(), 1u);
  EXPECT_EQ(event[0].rfind("! cal failed status=invalid_cal reason=uncertain model=full n=300 ", 0), 0u)
      << event[0];
  EXPECT_EQ(fields(b.cmd("cal get")[0]), kept);
}

TEST(DeviceLimits, TheBitLimitsAreTheDocumentedNumbers) {
  // ifit_dev_cal.c compares the top 16 bits of the floats (>= 0)
  const struct {
    float value;
    unsigned high;
  } limits[] = {{IFIT_DEV_COV_MIN, IFIT_DEV_COV_MIN_HIGH},
                {IFIT_DEV_ERR_PARTIAL_DEG, IFIT_DEV_ERR_PARTIAL_HIGH},
                {IFIT_DEV_ERR_MAX_DEG, IFIT_DEV_ERR_MAX_HIGH}};
  for (const auto &l : limits) {
    uint32_t bits;
    std::memcpy(&bits, &l.value, sizeof bits);
    EXPECT_EQ(bits, static_cast<uint32_t>(l.high) << 16) << l.value;
  }
}

TEST(DeviceCalibration, ASlowSweepIsAccepted) {
  // make stack-report's calibration: fwstack's spiral of 400 directions in
  // order from +z to -z (a board turned in one slow pass) on its soft and
  // hard iron, the first 300 of them (z down to -0.5). The running estimate
  // lies off while the lower part is unseen, yet the bins are kept: the fit
  // ends by itself and is used.
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("config progress 0")), "ok progress=0");
  const double scale[3] = {5200.0, 6100.0, 4700.0}, offset[3] = {350.0, -820.0, 140.0};
  const double golden = 3.14159265358979 * (3.0 - std::sqrt(5.0));
  std::vector<Sample> v;
  for (int i = 0; i < 300; i++) {
    const double z = 1.0 - 2.0 * (i + 0.5) / 400, r = std::sqrt(1.0 - z * z);
    const double u[3] = {r * std::cos(golden * i), r * std::sin(golden * i), z};
    int16_t m[3];
    for (int k = 0; k < 3; k++) m[k] = static_cast<int16_t>(std::lround(offset[k] + scale[k] * u[k]));
    v.push_back({m[0], m[1], m[2]});
  }
  ASSERT_EQ(last(b.cmd("cal start full 300")).rfind("ok", 0), 0u);
  const auto event = sense_all(b, v);
  ASSERT_EQ(event.size(), 1u);
  EXPECT_EQ(event[0].rfind("! cal done status=ok model=full n=300 ", 0), 0u) << event[0];
  EXPECT_GE(std::stod(fields(event[0]).at("cov")), IFIT_DEV_COV_MIN);
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("model"), "full");
}

TEST(DeviceCalibration, SensorSamplesSkipSaturationAndFinishByThemselves) {
  Board b;
  b.take();
  const auto v = warmed(make_samples(make_truth(2000.0, 0.5, kCentre), 300, 1.0, 16));
  ASSERT_EQ(last(b.cmd("cal start axis 300")), "ok collecting model=axis target=300 source=sensor");
  EXPECT_EQ(err_code(last(b.cmd("feed 1 2 3"))), "not_collecting");  // not a host collection
  uint32_t t = 0;
  for (size_t i = 0; i < v.size(); i++) {
    if (i % 10 == 0) b.sample(32767, 0, 0, t += 20, IFIT_DEV_MAG_SAT);  // refused
    b.sample(v[i].x, v[i].y, v[i].z, t += 20, i % 7 == 0 ? IFIT_DEV_ACC_SAT : 0);
  }
  const auto lines = b.take();
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].rfind("! cal done status=ok model=axis n=300 ", 0), 0u) << lines[0];
  b.sample(1, 2, 3, t += 20);  // after the end: ignored
  EXPECT_EQ(fields(last(b.cmd("cal sums"))).at("n"), "300");
}

TEST(DeviceCalibration, SpikesAreGatedAndCounted) {
  // Sensor samples on a sphere with a spike of 3 radii every 50th: the gate keeps
  // each out of the sums, and `p` lines and `cal status` count them.
  Board b;
  b.take();
  const auto v = make_samples(make_truth(2000.0, 0.5, kCentre), 500, 1.0, 17);
  ASSERT_EQ(last(b.cmd("cal start full")).rfind("ok", 0), 0u);
  uint32_t t = 0;
  int spikes = 0;
  for (size_t i = 0; i < v.size(); i++) {
    if (i >= 100 && i % 50 == 0) {  // after the first estimates
      b.sample(static_cast<int16_t>(v[i].x + 6000), v[i].y, v[i].z, t += 20), spikes++;
    }
    b.sample(v[i].x, v[i].y, v[i].z, t += 20);
    b.tick(t);
  }
  const auto lines = b.take();
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(fields(lines.back()).at("gated"), std::to_string(spikes));  // the last p line
  const auto st = fields(last(b.cmd("cal status")));
  EXPECT_EQ(st.at("gated"), std::to_string(spikes));
  EXPECT_EQ(st.at("n"), std::to_string(500 - IFIT_ENG_WARM_UP_N));  // after the warm-up
  ASSERT_EQ(last(b.cmd("cal stop")).rfind("ok", 0), 0u);
  EXPECT_EQ(fields(last(b.cmd("cal status"))).at("gated"), std::to_string(spikes));
  // a host collection takes the same spike
  ASSERT_EQ(last(b.cmd("cal start full 0 host")).rfind("ok", 0), 0u);
  for (size_t i = 0; i < 100; i++) b.cmd("feed " + std::to_string(v[i].x) + " " +
                                          std::to_string(v[i].y) + " " + std::to_string(v[i].z));
  EXPECT_EQ(fields(last(b.cmd("feed 9999 0 0"))).at("n"), "101");
  EXPECT_EQ(fields(last(b.cmd("cal status"))).at("gated"), "0");
}

// ---- EEPROM -----------------------------------------------------------------------

TEST(DeviceEeprom, SaveLoadClearAndRefusals) {
  Board b;
  b.take();
  EXPECT_EQ(err_code(last(b.cmd("cal save"))), "nothing_to_save");  // identity
  EXPECT_EQ(err_code(last(b.cmd("cal load"))), "none_stored");
  EXPECT_EQ(find_line(b.cmd("info"), "* cal stored"), "* cal stored none");
  ASSERT_EQ(last(b.cmd(kGoodSet)), "ok set");
  EXPECT_EQ(last(b.cmd("cal save")), "ok saved seq=0");
  EXPECT_EQ(err_code(last(b.cmd("cal save"))), "nothing_to_save");  // already stored
  const auto info = b.cmd("info");
  EXPECT_EQ(fields(find_line(info, "* cal stored")).at("seq"), "0");
  EXPECT_EQ(fields(find_line(info, "* cal active")).at("saved"), "yes");
  // a second calibration gets the next sequence number
  ASSERT_EQ(last(b.cmd("cal set sphere 2 5e-4 0 0 5e-4 0 5e-4 0 0 0 2000")), "ok set");
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("saved"), "no");
  EXPECT_EQ(last(b.cmd("cal save")), "ok saved seq=1");
  ASSERT_EQ(last(b.cmd(kGoodSet)), "ok set");
  EXPECT_EQ(last(b.cmd("cal load")), "ok loaded seq=1");
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("field"), "2e+03");
  EXPECT_EQ(last(b.cmd("cal clear")), "ok cleared");
  EXPECT_EQ(fields(b.cmd("cal get")[0]).at("model"), "identity");
  EXPECT_EQ(err_code(last(b.cmd("cal load"))), "none_stored");
  Board again(b.eeprom);
  EXPECT_NE(last(again.take()).find(" cal=none"), std::string::npos);
}

TEST(DeviceEeprom, AFailedWriteChangesNothing) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd(kGoodSet)), "ok set");
  ASSERT_EQ(last(b.cmd("cal save")), "ok saved seq=0");
  ASSERT_EQ(last(b.cmd("cal set sphere 2 5e-4 0 0 5e-4 0 5e-4 0 0 0 2000")), "ok set");
  const ifit_record in_use = b.dev.cal;
  // The k-th EEPROM write of the save fails (the cell keeps its old value),
  // for every k the save needs: err eeprom, nothing changed, the first
  // calibration still the stored one. With enough good writes it succeeds.
  long succeeded_with = -1;
  const std::vector<uint8_t> image = b.eeprom;
  for (long good = 0; good < 200 && succeeded_with < 0; good++) {
    b.eeprom = image;  // each try starts from the same stored state
    b.writes_left = good;
    const std::string reply = last(b.cmd("cal save"));
    b.writes_left = -1;
    if (reply.rfind("ok saved", 0) == 0) {
      succeeded_with = good;
      break;
    }
    EXPECT_EQ(err_code(reply), "eeprom") << good;
    EXPECT_TRUE(same_bytes(b.dev.cal, in_use)) << good;
    EXPECT_EQ(fields(b.cmd("cal get")[0]).at("saved"), "no");
    Board reboot(b.eeprom);
    reboot.take();
    EXPECT_EQ(fields(reboot.cmd("cal get")[0]).at("field"), "2.5e+03") << good;
  }
  EXPECT_GT(succeeded_with, 60);  // about a slot's worth of failures were tried
  const ifit_record saved = b.dev.cal;
  b.writes_left = 0;
  EXPECT_EQ(err_code(last(b.cmd("cal clear"))), "eeprom");
  EXPECT_TRUE(same_bytes(b.dev.cal, saved));
}

TEST(DeviceEeprom, AutosaveStoresAGoodFitAtOnceOrNotAtAll) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("config autosave 1")), "ok autosave=1");
  ASSERT_EQ(last(b.cmd("config progress 0")), "ok progress=0");
  const auto v = make_samples(make_truth(2000.0, 0.0, kCentre), 200, 1.0, 17);
  ASSERT_EQ(last(b.cmd("cal start sphere")).rfind("ok", 0), 0u);
  sense_all(b, v);
  EXPECT_EQ(last(b.cmd("cal stop")), "ok model=sphere saved=yes seq=0");
  Board reboot(b.eeprom);
  reboot.take();
  EXPECT_EQ(fields(reboot.cmd("cal get")[0]).at("source"), "board");
  // A collection that ends by itself is stored the same way.
  ASSERT_EQ(last(b.cmd("cal start sphere 200")).rfind("ok", 0), 0u);
  const auto event = sense_all(b, make_samples(make_truth(2050.0, 0.0, kCentre), 200, 1.0, 20), 5000);
  ASSERT_EQ(event.size(), 1u);
  EXPECT_EQ(fields(event[0]).at("saved"), "yes");
  EXPECT_EQ(fields(event[0]).at("seq"), "1");
  // Now with a failing EEPROM: err eeprom, the calibration in use unchanged.
  const ifit_record before = b.dev.cal;
  ASSERT_EQ(last(b.cmd("cal start sphere")).rfind("ok", 0), 0u);
  sense_all(b, make_samples(make_truth(2100.0, 0.0, kCentre), 200, 1.0, 18), 20000);
  b.writes_left = 5;
  const auto stop = b.cmd("cal stop");
  EXPECT_EQ(err_code(last(stop)), "eeprom");
  EXPECT_TRUE(same_bytes(b.dev.cal, before));
  // and by itself: `! cal failed status=eeprom`
  ASSERT_EQ(last(b.cmd("cal start sphere 200")).rfind("ok", 0), 0u);
  b.writes_left = 5;
  const auto failed = sense_all(b, make_samples(make_truth(2100.0, 0.0, kCentre), 200, 1.0, 19), 30000);
  ASSERT_EQ(failed.size(), 1u);
  EXPECT_EQ(failed[0].rfind("! cal failed status=eeprom model=sphere n=200 ", 0), 0u) << failed[0];
  EXPECT_TRUE(same_bytes(b.dev.cal, before));
}

// ---- cal set ----------------------------------------------------------------------

TEST(DeviceCalSet, ValidatesBeforeUse) {
  Board b;
  b.take();
  const ifit_record identity = b.dev.cal;
  struct Case {
    const char *line;
    const char *code;    // error code
    const char *reason;  // invalid_cal reason ("" for others)
  } cases[] = {
      {"cal set", "bad_args", ""},
      {"cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25", "bad_args", ""},        // 11 args
      {"cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500 1", "bad_args", ""}, // 13 args
      {"cal set auto 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500", "bad_args", ""},
      {"cal set ellipse 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500", "bad_args", ""},
      {"cal set sphere 3 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500", "bad_args", ""},
      {"cal set sphere 16 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500", "bad_args", ""},
      {"cal set sphere 2 nan 0 0 4e-4 0 4e-4 100 -50 25 2500", "bad_args", ""},
      {"cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 1e40", "bad_args", ""},
      {"cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 25OO", "bad_args", ""},
      {"cal set sphere 2 -4e-4 0 0 -4e-4 0 -4e-4 100 -50 25 2500", "invalid_cal", "not_pd"},
      {"cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2600", "invalid_cal", "scale"},
      {"cal set sphere 2 4e-3 0 0 4e-3 0 4e-3 100 -50 25 250", "invalid_cal", "field"},
      {"cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 40000 -50 25 2500", "invalid_cal", "offset"},
      {"cal set full 2 4e-4 5e-4 0 4e-4 0 4e-4 0 0 0 2500", "invalid_cal", "not_pd"},
  };
  for (const Case &c : cases) {
    const auto lines = b.cmd(c.line);
    ASSERT_EQ(lines.size(), 1u) << c.line;
    EXPECT_EQ(err_code(lines[0]), c.code) << c.line << " -> " << lines[0];
    if (*c.reason) {
      EXPECT_EQ(words(lines[0])[2], c.reason) << c.line << " -> " << lines[0];
    }
    EXPECT_TRUE(same_bytes(b.dev.cal, identity)) << c.line;
  }
  EXPECT_EQ(last(b.cmd(kGoodSet)), "ok set");
}

TEST(DeviceCalSet, KeepsTheUpperTriangleAndTheNumbers) {
  Board b;
  b.take();
  // field = det(A_inv)^(-1/3) for this A_inv (computed in double)
  const double a[6] = {2.1e-4, 1.5e-5, -2e-6, 1.9e-4, 3e-6, 2.05e-4};
  const double det = a[0] * (a[3] * a[5] - a[4] * a[4]) - a[1] * (a[1] * a[5] - a[4] * a[2]) +
                     a[2] * (a[1] * a[4] - a[3] * a[2]);
  char line[200];
  std::snprintf(line, sizeof line, "cal set full 4 %.9g %.9g %.9g %.9g %.9g %.9g 12.5 -7.25 3 %.9g",
                a[0], a[1], a[2], a[3], a[4], a[5], std::pow(det, -1.0 / 3.0));
  ASSERT_EQ(last(b.cmd(line)), "ok set");
  const auto get = b.cmd("cal get");
  const auto m = numbers(get[1], 2);
  const double want[9] = {a[0], a[1], a[2], a[1], a[3], a[4], a[2], a[4], a[5]};
  for (int i = 0; i < 9; i++) EXPECT_NEAR(m[i], want[i], 1e-7 * std::fabs(want[i])) << i;
  EXPECT_EQ(get[2], "* b 1.25e+01 -7.25e+00 3e+00");
  const auto f = fields(get[0]);
  EXPECT_EQ(f.at("fs"), "4");
  EXPECT_EQ(f.at("n"), "0");
  EXPECT_EQ(f.at("source"), "host");
}

// ---- settings ------------------------------------------------------------------------

TEST(DeviceConfig, ListsSetsAndAppliesTheSensorKeys) {
  Board b;
  b.take();
  const auto list = b.cmd("config");
  const std::vector<std::string> want = {"* mag_fs 2", "* mag_odr 50", "* accel_fs 2",
                                         "* autosave 0", "* progress 1", "ok"};
  EXPECT_EQ(list, want);
  EXPECT_EQ(last(b.cmd("config mag_fs 8")), "ok mag_fs=8");
  ASSERT_EQ(b.applied.size(), 2u);
  EXPECT_EQ(b.applied.back().mag_fs, 8);
  EXPECT_EQ(last(b.cmd("config mag_odr 100")), "ok mag_odr=100");
  EXPECT_EQ(last(b.cmd("config accel_fs 16")), "ok accel_fs=16");
  EXPECT_EQ(last(b.cmd("config progress 0")), "ok progress=0");
  EXPECT_EQ(b.applied.size(), 4u);  // progress is not a sensor setting
  const auto info = b.cmd("info");
  EXPECT_EQ(find_line(info, "* mag "), "* mag fs=8 odr=100 sens=0.320");
  EXPECT_EQ(find_line(info, "* accel "), "* accel fs=16 odr=100");
  EXPECT_EQ(last(b.cmd("config mag_odr 3")), "ok mag_odr=3");
  EXPECT_EQ(find_line(b.cmd("info"), "* mag "), "* mag fs=8 odr=3.125 sens=0.320");
}

// The firmware's io->apply takes the driver's codes from these positions
// (src/main.cpp): they must be what the driver's own tables give.
TEST(DeviceConfig, SettingIndexIsTheDriversCode) {
  for (uint16_t v = 0; v <= 255; v++) {
    const uint8_t value = static_cast<uint8_t>(v);
    const uint8_t fs = ifit_device_setting_index(IFIT_DEV_KEY_MAG_FS, value);
    const uint8_t odr = ifit_device_setting_index(IFIT_DEV_KEY_MAG_ODR, value);
    const uint8_t acc = ifit_device_setting_index(IFIT_DEV_KEY_ACCEL_FS, value);
    const uint8_t want_fs = lsm303d_mag_fs_code(value), want_odr = lsm303d_mag_odr_code(value),
                  want_acc = lsm303d_acc_fs_code(value);
    EXPECT_EQ(fs, want_fs == LSM303D_CODE_NONE ? IFIT_DEV_SETTING_NONE : want_fs) << v;
    EXPECT_EQ(odr, want_odr == LSM303D_CODE_NONE ? IFIT_DEV_SETTING_NONE : want_odr) << v;
    EXPECT_EQ(acc, want_acc == LSM303D_CODE_NONE ? IFIT_DEV_SETTING_NONE : want_acc) << v;
  }
}

TEST(DeviceConfig, RefusesBadKeysAndValues) {
  Board b;
  b.take();
  const char *bad[] = {"config mag_fs", "config mag_fs 3", "config mag_fs two", "config mag_odr 10",
                       "config accel_fs 12", "config autosave 2", "config progress -1",
                       "config speed 1", "config mag_fs 2 4", "config MAG_FS 2", "config mag_fs 2.0"};
  for (const char *line : bad) {
    EXPECT_EQ(err_code(last(b.cmd(line))), "bad_args") << line;
  }
  EXPECT_EQ(b.applied.size(), 1u);
  EXPECT_EQ(b.cmd("config")[0], "* mag_fs 2");
}

TEST(DeviceConfig, ASensorThatRefusesKeepsTheOldSettings) {
  Board b;
  b.take();
  b.sensor.status = LSM303D_E_VERIFY;  // the next configure fails
  const auto lines = b.cmd("config mag_fs 4");
  EXPECT_EQ(err_code(last(lines)), "sensor");
  EXPECT_EQ(b.applied.back().mag_fs, 2);  // the old settings were applied again
  EXPECT_EQ(b.cmd("config")[0], "* mag_fs 2");
  EXPECT_EQ(find_line(lines, "! sensor"), "! sensor err=verify_failed");  // even the old ones failed
  // While the sensor is failing, a setting is kept for its next configure.
  EXPECT_EQ(last(b.cmd("config mag_fs 4")), "ok mag_fs=4");
  EXPECT_EQ(ifit_device_settings(&b.dev)->mag_fs, 4);
}

TEST(DeviceConfig, FullScaleIsFixedDuringASensorCollection) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("cal start")).rfind("ok", 0), 0u);
  EXPECT_EQ(err_code(last(b.cmd("config mag_fs 4"))), "busy");
  EXPECT_EQ(last(b.cmd("config mag_fs 2")), "ok mag_fs=2");  // no change: fine
  EXPECT_EQ(last(b.cmd("config mag_odr 25")), "ok mag_odr=25");
}

// ---- streams -------------------------------------------------------------------------

TEST(DeviceStream, RawLinesAtTheRequestedRate) {
  Board b;
  b.take();
  EXPECT_EQ(last(b.cmd("stream raw")), "ok streaming kind=raw rate=10");
  for (uint32_t t = 0; t < 10000; t += 20) b.sample(100, -200, 300, t, 0, 1, 2, 16000);
  const auto lines = b.take();
  EXPECT_NEAR(static_cast<double>(lines.size()), 100.0, 1.0);
  EXPECT_EQ(lines[0], "s raw 0 100 -200 300 1 2 16000 -");
  EXPECT_EQ(lines[1], "s raw 100 100 -200 300 1 2 16000 -");
  EXPECT_EQ(last(b.cmd("stop")), "ok stopped");
  b.sample(1, 2, 3, 20000);
  EXPECT_TRUE(b.take().empty());
  EXPECT_EQ(last(b.cmd("stop")), "ok stopped");  // fine when not streaming
}

TEST(DeviceStream, RateEqualToTheDataRateLosesNothingToJitter) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("stream raw 50")), "ok streaming kind=raw rate=50");
  uint32_t t = 0;
  for (int i = 0; i < 500; i++) b.sample(1, 2, 3, t += (i % 3 == 0 ? 19 : (i % 3 == 1 ? 21 : 20)));
  EXPECT_EQ(b.take().size(), 500u);
}

// The `s` line of a sample goes out before the sample enters the
// collection: the running estimate every 32 samples (and the solve at the
// end) come after it, so the line is never late or dropped for their sake.
std::vector<uint16_t> g_sums_at_s;  // samples in the sums when each `s` line started
void spy_write(void *ctx, const char *text, uint8_t len) {
  Board *b = static_cast<Board *>(ctx);
  if (len != 0 && text[0] == 's' && (b->out.empty() || b->out.back() == '\n')) {
    g_sums_at_s.push_back(b->dev.eng.mom.n);
  }
  Board::write_cb(ctx, text, len);
}

TEST(DeviceStream, EverySampleStreamsBeforeTheCollectionTakesIt) {
  Board b;
  b.io.write = &spy_write;
  g_sums_at_s.clear();
  b.take();
  ASSERT_EQ(last(b.cmd("stream raw 50")), "ok streaming kind=raw rate=50");
  ASSERT_EQ(last(b.cmd("cal start sphere 100")).rfind("ok collecting", 0), 0u);
  const double c[3] = {100, -50, 30};
  const auto v = warmed(board::make_samples(board::make_truth(3000, 0.0, c), 100, 2.0, 7));
  for (size_t i = 0; i < v.size(); i++) b.sample(v[i].x, v[i].y, v[i].z, 20 * (uint32_t)i);
  const auto lines = b.take();
  const size_t n = v.size(), warm = IFIT_ENG_WARM_UP_N, every = IFIT_ENG_ESTIMATE_EVERY;
  ASSERT_EQ(g_sums_at_s.size(), n);  // none lost, those of the estimates included
  for (size_t i = 0; i < n; i++) {  // the warm-up's sums start over at each of its estimates
    EXPECT_EQ(g_sums_at_s[i], i < warm ? i % every : i - warm) << "line " << i;
  }
  ASSERT_EQ(lines.size(), n + 1);
  EXPECT_EQ(lines[n - 1].rfind("s raw " + std::to_string(20 * (n - 1)) + " ", 0), 0u) << lines[n - 1];
  EXPECT_EQ(lines[n].rfind("! cal done status=ok", 0), 0u) << lines[n];  // after the last line
}

TEST(DeviceStream, FlagsSaturationAndLostSamples) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("stream raw 10")).rfind("ok", 0), 0u);
  b.sample(1, 2, 3, 0, IFIT_DEV_MAG_SAT);
  b.sample(1, 2, 3, 20, IFIT_DEV_OVERRUN);  // not due: its loss shows on the next line
  b.sample(1, 2, 3, 100);
  b.sample(1, 2, 3, 200, IFIT_DEV_ACC_SAT | IFIT_DEV_OVERRUN);
  b.sample(1, 2, 3, 300);
  const auto lines = b.take();
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(words(lines[0]).back(), "S");
  EXPECT_EQ(words(lines[1]).back(), "O");
  EXPECT_EQ(words(lines[2]).back(), "SO");
  EXPECT_EQ(words(lines[3]).back(), "-");
}

TEST(DeviceStream, AFullPortGetsFewerLinesNeverPartOfOne) {
  Board b;
  b.take();
  ASSERT_EQ(last(b.cmd("stream raw 50")).rfind("ok", 0), 0u);
  b.limit_tx = true;
  for (uint32_t i = 0; i < 200; i++) {
    b.tx_room = i % 2 ? 100 : 10;  // every other sample the port is nearly full
    b.sample(-32768, -32768, -32768, 20 * i, 0, -32768, -32768, -32768);
  }
  const auto lines = b.take();
  EXPECT_EQ(lines.size(), 100u);
  for (const auto &l : lines) ASSERT_EQ(words(l).size(), 10u) << l;
  EXPECT_TRUE(b.out.empty());
  // Replies are never dropped.
  b.tx_room = 0;
  EXPECT_EQ(last(b.cmd("ping")), "ok pong");
}

TEST(DeviceStream, CalibratedKindsNeedACalibration) {
  Board b;
  b.take();
  for (const char *kind : {"cal", "unit", "heading"}) {
    EXPECT_EQ(err_code(last(b.cmd(std::string("stream ") + kind))), "no_cal") << kind;
  }
  const char *bad[] = {"stream", "stream foo", "stream raw 0", "stream raw 51", "stream raw 10 1",
                       "stream raw x", "stream RAW"};
  for (const char *line : bad) EXPECT_EQ(err_code(last(b.cmd(line))), "bad_args") << line;
  ASSERT_EQ(last(b.cmd("config mag_odr 6")), "ok mag_odr=6");
  EXPECT_EQ(last(b.cmd("stream raw")), "ok streaming kind=raw rate=6");  // default capped
  EXPECT_EQ(err_code(last(b.cmd("stream raw 7"))), "bad_args");
  ASSERT_EQ(last(b.cmd(kGoodSet)), "ok set");
  EXPECT_EQ(last(b.cmd("stream heading 6")), "ok streaming kind=heading rate=6");
  ASSERT_EQ(last(b.cmd("cal clear")), "ok cleared");  // no calibration: the stream stops
  b.sample(1, 2, 3, 0);
  EXPECT_TRUE(b.take().empty());
}

TEST(DeviceStream, HeadingOfAFlatBoard) {
  Board b;
  b.take();
  // Unit sphere of 2500 counts around the origin; field north and down.
  ASSERT_EQ(last(b.cmd("cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 0 0 0 2500")), "ok set");
  ASSERT_EQ(last(b.cmd("stream heading 50")).rfind("ok", 0), 0u);
  // Board flat, nose (x) pointing east: north is along body -y... and +y is north
  // when x points east. Field: 1500 north, -2000 down.
  b.sample(0, 1500, -2000, 0, 0, 0, 0, 16384);
  b.sample(1500, 0, -2000, 20, 0, 0, 0, 16384);     // x north
  b.sample(0, 1500, -2000, 40, 0, 2000, 0, 16260);  // x east, nose up a little
  const auto lines = b.take();
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0], "s heading 0 90.00 0.00 0.00");
  EXPECT_EQ(lines[1], "s heading 20 0.00 0.00 0.00");
  const auto v = numbers(lines[2], 3);
  EXPECT_NEAR(v[1], std::atan2(2000.0, 16260.0) * 180.0 / 3.14159265, 0.01);
}

TEST(DeviceStream, RescalesRawCountsToTheCalibrationsFullScale) {
  Board b;
  b.take();
  // Made at 2 gauss (0.080 mgauss/count); used at 4 gauss (0.160): the same
  // field gives half the counts and must give the same microtesla.
  ASSERT_EQ(last(b.cmd("cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500")), "ok set");
  ASSERT_EQ(last(b.cmd("stream cal 50")).rfind("ok", 0), 0u);
  b.sample(2600, -50, 25, 0);  // on the sphere: +x
  EXPECT_EQ(b.take(), std::vector<std::string>{"s cal 0 20.000 0.000 0.000 20.000"});
  ASSERT_EQ(last(b.cmd("config mag_fs 4")), "ok mag_fs=4");
  b.sample(1300, -25, 12, 20);  // the same field at half the counts (z rounded)
  const auto lines = b.take();
  ASSERT_EQ(lines.size(), 1u);
  const auto v = numbers(lines[0], 3);
  EXPECT_NEAR(v[0], 20.0, 0.01);
  EXPECT_NEAR(v[2], -0.008, 0.01);
  EXPECT_NEAR(v[3], 20.0, 0.01);
}

// ---- progress and events ---------------------------------------------------------------

TEST(DeviceProgress, TwiceASecondWhileCollecting) {
  Board b;
  b.take();
  for (uint32_t t = 0; t < 2000; t += 10) b.tick(t);
  EXPECT_TRUE(b.take().empty());  // not collecting
  ASSERT_EQ(last(b.cmd("cal start")).rfind("ok", 0), 0u);
  const auto v = make_samples(make_truth(2000.0, 0.0, kCentre), 1000, 1.0, 19, 0.0);
  uint32_t t = 2000;
  for (const Sample &s : v) {
    b.sample(s.x, s.y, s.z, t);
    b.tick(t);
    t += 20;
  }
  const auto lines = b.take();
  EXPECT_NEAR(static_cast<double>(lines.size()), 1000 * 20 / 500.0, 1.0);
  const auto first = fields(lines.front());
  EXPECT_EQ(first.at("res"), "-");  // before the first estimate
  EXPECT_EQ(first.at("hint"), "-");
  const auto f = fields(lines.back());
  EXPECT_EQ(words(lines.back())[0], "p");
  EXPECT_NEAR(std::stod(f.at("cov")), 0.5, 0.05);  // the upper half only
  EXPECT_EQ(f.at("hint"), "-z");
  EXPECT_LT(std::stod(f.at("res")), 2e-3);
  ASSERT_EQ(last(b.cmd("config progress 0")), "ok progress=0");
  for (uint32_t u = t; u < t + 2000; u += 10) b.tick(u);
  EXPECT_TRUE(b.take().empty());
}

TEST(DeviceEvents, SensorLostAndBack) {
  Board b;
  b.take();
  b.set_sensor(0);
  EXPECT_TRUE(b.take().empty());  // no change, no event
  b.set_sensor(LSM303D_E_NO_DEVICE, 0, 0);
  EXPECT_EQ(b.take(), std::vector<std::string>{"! sensor err=no_device"});
  b.set_sensor(LSM303D_E_TIMEOUT, 0, 0);
  EXPECT_EQ(b.take(), std::vector<std::string>{"! sensor err=timeout"});
  EXPECT_EQ(find_line(b.cmd("info"), "* sensor "), "* sensor timeout addr=0x00 id=0x00");
  b.set_sensor(0);
  EXPECT_EQ(b.take(), std::vector<std::string>{"! sensor ok"});
  EXPECT_EQ(find_line(b.cmd("info"), "* sensor "), "* sensor ok addr=0x1d id=0x49");
}

TEST(DeviceOutput, WritesInSmallChunks) {
  Board b;
  b.chunks.clear();
  b.cmd("info");
  for (const auto &c : b.chunks) EXPECT_LE(c.size(), IFIT_DEV_CHUNK);
}
