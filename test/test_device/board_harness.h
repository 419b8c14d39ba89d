// A board for the native tests: ifit_device on RAM I/O. Bytes in, lines
// out; an EEPROM image with write-failure injection; a fake sensor that
// reports what the test says when the device applies settings.
// Header-only so both test_device and test_shell can include it.
#ifndef IFIT_TEST_BOARD_HARNESS_H
#define IFIT_TEST_BOARD_HARNESS_H

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "ifit_device.h"
#include "ironfit.h"
#include "lsm303d.h"

namespace board {

struct Board {
  ifit_device dev{};
  ifit_dev_io io{};
  ifit_rec_store store{};
  std::vector<uint8_t> eeprom;
  std::string out;                       // everything the device wrote, not yet taken
  std::vector<std::string> chunks;       // each io->write call, for chunking checks
  std::vector<ifit_dev_settings> applied;  // every apply() call
  ifit_dev_sensor sensor{0, 0x1d, 0x49};   // what apply() reports
  bool limit_tx = false;
  uint16_t tx_room = 0;
  long writes_left = -1;  // EEPROM writes that still work (-1: all)
  long eeprom_writes = 0;

  explicit Board(std::vector<uint8_t> image = std::vector<uint8_t>(1024, 0xFF), bool boot = true)
      : eeprom(std::move(image)) {
    io.ctx = this;
    io.write = &Board::write_cb;
    io.tx_free = &Board::tx_free_cb;
    io.apply = &Board::apply_cb;
    io.sensor_name = &Board::sensor_name_cb;
    io.store = &store;
    io.board = "uno";
    store.read = &Board::ee_read;
    store.write = &Board::ee_write;
    store.ctx = this;
    store.base = 0;
    store.size = static_cast<uint16_t>(eeprom.size());
    if (boot) this->boot();
  }
  Board(const Board &) = delete;
  Board &operator=(const Board &) = delete;

  void boot() { ifit_device_init(&dev, &io); }

  void bytes(const std::string &s) {
    for (char c : s) ifit_device_on_byte(&dev, static_cast<uint8_t>(c));
  }
  // Complete lines written so far (and forget them).
  std::vector<std::string> take() {
    std::vector<std::string> lines;
    size_t start = 0;
    for (size_t i = 0; i < out.size(); i++) {
      if (out[i] == '\n') {
        lines.push_back(out.substr(start, i - start));
        start = i + 1;
      }
    }
    out.erase(0, start);
    return lines;
  }
  std::vector<std::string> cmd(const std::string &line) {
    bytes(line + "\n");
    return take();
  }
  void sample(int16_t mx, int16_t my, int16_t mz, uint32_t t_ms, uint8_t flags = 0,
              int16_t ax = 0, int16_t ay = 0, int16_t az = 16384) {
    const int16_t m[3] = {mx, my, mz}, a[3] = {ax, ay, az};
    ifit_device_on_sample(&dev, m, a, flags, t_ms);
  }
  void tick(uint32_t t_ms) { ifit_device_tick(&dev, t_ms); }
  void set_sensor(uint8_t status, uint8_t addr = 0x1d, uint8_t id = 0x49) {
    const ifit_dev_sensor s{status, addr, id};
    ifit_device_set_sensor(&dev, &s);
  }

  static void write_cb(void *ctx, const char *text, uint8_t len) {
    Board *b = static_cast<Board *>(ctx);
    b->out.append(text, len);
    b->chunks.emplace_back(text, len);
  }
  static uint16_t tx_free_cb(void *ctx) {
    Board *b = static_cast<Board *>(ctx);
    return b->limit_tx ? b->tx_room : 0xFFFF;
  }
  static void apply_cb(void *ctx, const ifit_dev_settings *s, ifit_dev_sensor *out) {
    Board *b = static_cast<Board *>(ctx);
    b->applied.push_back(*s);
    *out = b->sensor;
  }
  static const char *sensor_name_cb(uint8_t status) { return lsm303d_status_name(status); }
  static uint8_t ee_read(void *ctx, uint16_t addr) {
    return static_cast<Board *>(ctx)->eeprom.at(addr);
  }
  static void ee_write(void *ctx, uint16_t addr, uint8_t v) {
    Board *b = static_cast<Board *>(ctx);
    b->eeprom_writes++;
    if (b->writes_left == 0) return;  // the cell keeps its old value
    if (b->writes_left > 0) b->writes_left--;
    b->eeprom.at(addr) = v;
  }
};

// Two records with the same bytes (padding included: both come from memset or copies).
inline bool same_bytes(const ifit_record &a, const ifit_record &b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

// ---- reading lines ---------------------------------------------------------

inline std::vector<std::string> words(const std::string &line) {
  std::vector<std::string> w;
  std::istringstream in(line);
  for (std::string s; in >> s;) w.push_back(s);
  return w;
}

inline bool is_final(const std::string &line) {
  return line == "ok" || line.rfind("ok ", 0) == 0 || line.rfind("err ", 0) == 0;
}

inline int finals(const std::vector<std::string> &lines) {
  int n = 0;
  for (const auto &l : lines) n += is_final(l);
  return n;
}

inline std::string last(const std::vector<std::string> &lines) {
  return lines.empty() ? std::string() : lines.back();
}

// The error code of an `err` line ("" for other lines).
inline std::string err_code(const std::string &line) {
  if (line.rfind("err ", 0) != 0) return "";
  const auto w = words(line);
  return w.size() > 1 ? w[1] : "";
}

// key=value fields of a line.
inline std::map<std::string, std::string> fields(const std::string &line) {
  std::map<std::string, std::string> f;
  for (const auto &w : words(line)) {
    const auto eq = w.find('=');
    if (eq != std::string::npos) f[w.substr(0, eq)] = w.substr(eq + 1);
  }
  return f;
}

// The line starting with `prefix` (empty if none).
inline std::string find_line(const std::vector<std::string> &lines, const std::string &prefix) {
  for (const auto &l : lines)
    if (l.rfind(prefix, 0) == 0) return l;
  return "";
}

// Numbers after the first `skip` words of a line.
inline std::vector<double> numbers(const std::string &line, size_t skip) {
  std::vector<double> v;
  const auto w = words(line);
  for (size_t i = skip; i < w.size(); i++) v.push_back(std::strtod(w[i].c_str(), nullptr));
  return v;
}

// ---- synthetic data ---------------------------------------------------------

// m = A h + b (+ noise), h uniform on the unit sphere, A symmetric positive
// definite (so the calibration the fit should find is A^-1), in counts.
struct Truth {
  double a[3][3];
  double b[3];
  double a_inv[3][3];
  double field;  // det(A)^(1/3)
};

inline Truth make_truth(double field, double skew, const double b[3]) {
  Truth t{};
  // A = field * (I + skew * S), S a fixed symmetric matrix; then rescale to det = field^3
  const double s[3][3] = {{0.10, 0.05, -0.03}, {0.05, -0.08, 0.04}, {-0.03, 0.04, -0.02}};
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) t.a[i][j] = (i == j ? 1.0 : 0.0) + skew * s[i][j];
  const double (&m)[3][3] = t.a;
  const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                     m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                     m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  const double k = field / std::cbrt(det);
  for (auto &row : t.a)
    for (double &x : row) x *= k;
  const double (&a)[3][3] = t.a;
  const double d = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                   a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                   a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
  t.a_inv[0][0] = (a[1][1] * a[2][2] - a[1][2] * a[2][1]) / d;
  t.a_inv[0][1] = (a[0][2] * a[2][1] - a[0][1] * a[2][2]) / d;
  t.a_inv[0][2] = (a[0][1] * a[1][2] - a[0][2] * a[1][1]) / d;
  t.a_inv[1][0] = (a[1][2] * a[2][0] - a[1][0] * a[2][2]) / d;
  t.a_inv[1][1] = (a[0][0] * a[2][2] - a[0][2] * a[2][0]) / d;
  t.a_inv[1][2] = (a[0][2] * a[1][0] - a[0][0] * a[1][2]) / d;
  t.a_inv[2][0] = (a[1][0] * a[2][1] - a[1][1] * a[2][0]) / d;
  t.a_inv[2][1] = (a[0][1] * a[2][0] - a[0][0] * a[2][1]) / d;
  t.a_inv[2][2] = (a[0][0] * a[1][1] - a[0][1] * a[1][0]) / d;
  for (int i = 0; i < 3; i++) t.b[i] = b[i];
  t.field = field;
  return t;
}

struct Sample {
  int16_t x, y, z;
};

inline std::vector<Sample> make_samples(const Truth &t, int n, double noise, unsigned seed,
                                        double z_min = -1.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(z_min, 1.0), phi(0.0, 2.0 * 3.14159265358979);
  std::vector<Sample> v;
  for (int i = 0; i < n; i++) {
    const double z = u(rng), p = phi(rng), r = std::sqrt(1.0 - z * z);
    const double h[3] = {r * std::cos(p), r * std::sin(p), z};
    double m[3];
    for (int k = 0; k < 3; k++) {
      m[k] = t.b[k] + noise * g(rng);
      for (int j = 0; j < 3; j++) m[k] += t.a[k][j] * h[j];
    }
    v.push_back({static_cast<int16_t>(std::lround(m[0])), static_cast<int16_t>(std::lround(m[1])),
                 static_cast<int16_t>(std::lround(m[2]))});
  }
  return v;
}

}  // namespace board

#endif  // IFIT_TEST_BOARD_HARNESS_H
