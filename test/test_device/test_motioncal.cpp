// The firmware's MotionCal mode (docs/MOTIONCAL.md) as MotionCal sees it:
// `Raw:` lines in its units, its 68-byte packet checked, converted, used,
// stored and echoed; garbage, broken packets and bad calibrations change
// nothing; the shell keeps answering; the mode resumes after a reset.
// The packets are built here from the document's layout (not with the
// firmware's code), with their own CRC-16/MODBUS.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "board_harness.h"
#include "ifit_device.h"
#include "ifit_record.h"

using namespace board;

namespace {

// CRC-16/MODBUS, bit by bit from its definition.
uint16_t modbus_crc(const std::vector<uint8_t> &d) {
  uint16_t crc = 0xFFFF;
  for (uint8_t byte : d) {
    crc ^= byte;
    for (int k = 0; k < 8; k++) crc = (crc & 1) ? static_cast<uint16_t>((crc >> 1) ^ 0xA001) : crc >> 1;
  }
  return crc;
}

struct McCal {
  float v[3];     // offsets, uT
  float field;    // uT
  float w[3][3];  // soft iron, symmetric
};

// The 68 bytes: magic, 6 zero floats, V, B, W diagonal, W xy xz yz, CRC low first.
std::string packet(const McCal &c) {
  const float f[16] = {0, 0, 0, 0, 0, 0, c.v[0], c.v[1], c.v[2], c.field,
                       c.w[0][0], c.w[1][1], c.w[2][2], c.w[0][1], c.w[0][2], c.w[1][2]};
  std::vector<uint8_t> d = {117, 84};
  const uint8_t *p = reinterpret_cast<const uint8_t *>(f);  // little-endian hosts
  d.insert(d.end(), p, p + sizeof f);
  const uint16_t crc = modbus_crc(d);
  d.push_back(static_cast<uint8_t>(crc & 0xFF));
  d.push_back(static_cast<uint8_t>(crc >> 8));
  return std::string(d.begin(), d.end());
}

// W with determinant 1 (a symmetric I + small S, rescaled), V and B in uT.
McCal good_cal() {
  McCal c{{12.5f, -30.25f, 4.0f}, 48.0f, {{1.05f, 0.02f, -0.01f}, {0.02f, 0.97f, 0.03f}, {-0.01f, 0.03f, 0.99f}}};
  double m[3][3];
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) m[i][j] = c.w[i][j];
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                     m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                     m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  const double k = 1.0 / std::cbrt(det);
  for (auto &row : c.w)
    for (float &x : row) x = static_cast<float>(x * k);
  return c;
}

// Lines (CR LF stripped) of what the board wrote, and whether each ended in CR LF.
std::vector<std::string> crlf_lines(Board &b, bool *all_crlf = nullptr) {
  auto lines = b.take();
  bool ok = true;
  for (auto &l : lines) {
    if (!l.empty() && l.back() == '\r') {
      l.pop_back();
    } else if (l.rfind("Raw:", 0) == 0 || l.rfind("Cal", 0) == 0) {
      ok = false;
    }
  }
  if (all_crlf) *all_crlf = ok;
  return lines;
}

std::vector<double> values_after(const std::string &line, const std::string &tag) {
  EXPECT_EQ(line.rfind(tag, 0), 0u) << line;
  std::vector<double> v;
  std::string rest = line.substr(tag.size());
  size_t start = 0;
  while (start <= rest.size()) {
    const size_t comma = rest.find(',', start);
    const std::string f = rest.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    EXPECT_EQ(f.find(' '), std::string::npos) << line;
    v.push_back(std::strtod(f.c_str(), nullptr));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return v;
}

// MotionCal's own acceptance of an echoed value (is_float_ok).
bool float_ok(double echoed, double sent) {
  return std::fabs(echoed - sent) <= 0.0001 + 0.00003 * std::fabs(sent);
}

void start_mode(Board &b, const std::string &cmd = "stream motioncal 50") {
  b.take();
  ASSERT_EQ(last(b.cmd(cmd)), "ok streaming kind=motioncal rate=" + cmd.substr(cmd.rfind(' ') + 1));
}

}  // namespace

TEST(MotionCal, RawLinesAreInMotionCalsUnitsAndEndInCrLf) {
  Board b;
  start_mode(b);
  // 2 gauss: 0.080 mgauss per count; 2 g: 16384 counts per g, 8192 per g wanted.
  b.sample(1000, -2501, 37, 20, 0, 16384, -3, 8191);
  bool crlf = false;
  auto lines = crlf_lines(b, &crlf);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_TRUE(crlf);
  EXPECT_EQ(lines[0], "Raw:8192,-2,4096,0,0,0,80,-200,3");  // -1.5 -> -2, 4095.5 -> 4096, 2.96 -> 3
  // 12 gauss (0.479) and 16 g (0.732 mg per count: 6 per count, clipped to int16).
  EXPECT_EQ(last(b.cmd("config mag_fs 12")), "ok mag_fs=12");
  EXPECT_EQ(last(b.cmd("config accel_fs 16")), "ok accel_fs=16");
  b.take();
  b.sample(1000, -32768, 32767, 1000, 0, 6000, -1, -5462);
  lines = crlf_lines(b);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "Raw:32767,-6,-32768,0,0,0,479,-15696,15695");
}

TEST(MotionCal, APacketIsConvertedUsedStoredAndEchoed) {
  Board b;
  start_mode(b);
  const McCal c = good_cal();
  b.bytes(packet(c));
  bool crlf = false;
  const auto lines = crlf_lines(b, &crlf);
  ASSERT_EQ(lines.size(), 3u) << b.out;
  EXPECT_TRUE(crlf);
  const auto f = fields(lines[0]);
  EXPECT_EQ(lines[0].rfind("! motioncal model=full status=ok", 0), 0u) << lines[0];
  EXPECT_EQ(f.at("source"), "motioncal");
  EXPECT_EQ(f.at("saved"), "yes");
  EXPECT_EQ(f.at("fs"), "2");
  // Ours at 2 gauss (u = 0.008 uT per count): field = B / u, b = V / u, A_inv = W / field.
  const double u = 0.008;
  const ifit_record &r = b.dev.cal;
  EXPECT_NEAR(r.field, 48.0 / u, 1e-6 * 6000);
  for (int i = 0; i < 3; i++) {
    EXPECT_NEAR(r.b[i], c.v[i] / u, 1e-6 * 4000);
    for (int j = 0; j < 3; j++) EXPECT_NEAR(r.a_inv[3 * i + j], c.w[i][j] * u / 48.0, 2e-7 * u / 48.0 * 1.1);
  }
  EXPECT_EQ(r.source, IFIT_REC_SRC_MOTIONCAL);
  // The echo: Cal1 (6 zeros, V, B), Cal2 (W row-major), 4 decimals, accepted by MotionCal.
  const auto cal1 = values_after(lines[1], "Cal1:"), cal2 = values_after(lines[2], "Cal2:");
  ASSERT_EQ(cal1.size(), 10u);
  ASSERT_EQ(cal2.size(), 9u);
  const double sent1[10] = {0, 0, 0, 0, 0, 0, c.v[0], c.v[1], c.v[2], c.field};
  for (int i = 0; i < 10; i++) EXPECT_TRUE(float_ok(cal1[i], sent1[i])) << lines[1];
  for (int i = 0; i < 9; i++) EXPECT_TRUE(float_ok(cal2[i], c.w[i / 3][i % 3])) << lines[2];
  EXPECT_NE(lines[1].find("12.5000,-30.2500,4.0000,48.0000"), std::string::npos) << lines[1];
  // Stored: a new boot loads it.
  Board again(b.eeprom);
  EXPECT_TRUE(same_bytes(again.dev.cal, b.dev.cal));
}

TEST(MotionCal, GarbageAndBrokenPacketsAreSkippedAndTheNextOneFound) {
  Board b;
  start_mode(b);
  const McCal c = good_cal();
  std::string broken = packet(c);
  broken[30] = static_cast<char>(broken[30] ^ 0x40);  // one bit: the CRC fails
  McCal other = c;
  other.v[0] = -7.0f;
  // garbage with a lone 117, a broken packet, then a good one right after
  b.bytes(std::string("xu\x01") + broken + packet(other));
  const auto lines = crlf_lines(b);
  const std::string ev = find_line(lines, "! motioncal");
  ASSERT_FALSE(ev.empty()) << b.out;
  EXPECT_NEAR(b.dev.cal.b[0], -7.0 / 0.008, 1e-3);
  // a good packet inside the tail of a broken candidate (resynchronised on 117 84)
  Board b2;
  start_mode(b2);
  std::string half = packet(c).substr(0, 40);
  b2.bytes(half + packet(other));
  EXPECT_FALSE(find_line(crlf_lines(b2), "! motioncal").empty());
  EXPECT_EQ(b2.dev.cal.source, IFIT_REC_SRC_MOTIONCAL);
}

TEST(MotionCal, ABadCrcOrABadCalibrationChangesNothing) {
  Board b;
  ASSERT_EQ(last(b.cmd("cal set sphere 2 4e-4 0 0 4e-4 0 4e-4 100 -50 25 2500")), "ok set");
  ASSERT_EQ(last(b.cmd("cal save")).rfind("ok saved", 0), 0u);
  start_mode(b);
  const ifit_record before = b.dev.cal;
  const std::vector<uint8_t> image = b.eeprom;
  std::string bad = packet(good_cal());
  bad[66] = static_cast<char>(bad[66] ^ 1);
  b.bytes(bad);
  EXPECT_TRUE(find_line(crlf_lines(b), "! motioncal").empty());
  // good CRC around calibrations our validation refuses
  McCal not_pd = good_cal();
  not_pd.w[0][0] = -not_pd.w[0][0];
  McCal weak = good_cal();
  weak.field = 5.0f;  // 5 uT: below 10
  McCal nan = good_cal();
  nan.v[1] = std::nanf("");
  const char *reasons[] = {"not_pd", "field", "not_finite"};
  const McCal *cals[] = {&not_pd, &weak, &nan};
  for (int i = 0; i < 3; i++) {
    b.bytes(packet(*cals[i]));
    const auto lines = crlf_lines(b);
    ASSERT_EQ(lines.size(), 1u) << b.out;
    EXPECT_EQ(lines[0].rfind("! motioncal invalid_cal ", 0), 0u) << lines[0];  // an event: no command asked
    EXPECT_EQ(words(lines[0])[3], reasons[i]);
  }
  EXPECT_TRUE(same_bytes(b.dev.cal, before));
  EXPECT_EQ(b.eeprom, image);
}

TEST(MotionCal, TheShellKeepsAnsweringAndAPacketOutsideTheModeIsIgnored) {
  Board b;
  start_mode(b);
  EXPECT_EQ(last(b.cmd("ping")), "ok pong");
  EXPECT_EQ(last(b.cmd("cal status")).rfind("ok", 0), 0u) << b.out;  // its 'u' is held, then given back
  EXPECT_EQ(err_code(last(b.cmd("uu ping"))), "unknown_command");  // the text, whole
  b.bytes(packet(good_cal()));
  b.take();
  EXPECT_EQ(last(b.cmd("ping")), "ok pong");  // the packet's bytes never reached the shell
  // `cal clear` ends the calibrated streams, not this one (it needs no calibration)
  EXPECT_EQ(last(b.cmd("cal clear")).rfind("ok", 0), 0u);
  b.sample(100, 200, 300, 5000);
  EXPECT_EQ(last(crlf_lines(b)), "Raw:0,0,8192,0,0,0,8,16,24");
  EXPECT_EQ(last(b.cmd("stop")), "ok stopped");
  const ifit_record before = b.dev.cal;
  McCal other = good_cal();
  other.field = 30.0f;
  b.bytes(packet(other) + "\n");
  EXPECT_TRUE(same_bytes(b.dev.cal, before));
  b.take();
  EXPECT_EQ(last(b.cmd("ping")), "ok pong");
}

TEST(MotionCal, TheModeResumesAfterAResetUntilStopped) {
  Board b;
  start_mode(b, "stream motioncal 25");
  const size_t boot_byte = 2 * IFIT_REC_SIZE;
  EXPECT_EQ(b.eeprom[boot_byte], 25);
  Board again(b.eeprom);
  again.take();
  again.sample(100, 200, 300, 20);
  EXPECT_EQ(last(crlf_lines(again)), "Raw:0,0,8192,0,0,0,8,16,24");  // az: 1 g
  EXPECT_EQ(last(again.cmd("stop")), "ok stopped");
  EXPECT_EQ(again.eeprom[boot_byte], 0xFF);
  Board third(again.eeprom);
  third.take();
  third.sample(100, 200, 300, 20);
  EXPECT_TRUE(third.take().empty());
  // another stream kind forgets it too, and never writes when nothing changes
  start_mode(third, "stream motioncal 10");
  EXPECT_EQ(last(third.cmd("stream raw 10")), "ok streaming kind=raw rate=10");
  EXPECT_EQ(third.eeprom[boot_byte], 0xFF);
  const long writes = third.eeprom_writes;
  third.cmd("stop");
  third.cmd("stream raw 5");
  EXPECT_EQ(third.eeprom_writes, writes);
}
