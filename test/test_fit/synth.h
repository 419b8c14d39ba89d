// Synthetic magnetometer data for the fit tests: a known truth m = A h + b
// (A symmetric positive definite, counts; h unit field directions), noise
// as a fraction of the field, rounded to int16 counts. Deterministic
// (splitmix64 + Box-Muller in double), independent of the core.
#ifndef TEST_FIT_SYNTH_H
#define TEST_FIT_SYNTH_H

#include <cmath>
#include <cstdint>
#include <vector>

namespace synth {

struct Rng {
  uint64_t s;
  explicit Rng(uint64_t seed) : s(seed * 0x2545F4914F6CDD1Dull + 1) {}
  uint64_t next() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return (next() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
  double range(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double gauss() {
    const double u = 1.0 - uniform(), v = uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(6.283185307179586 * v);
  }
};

struct Mat3 {
  double m[3][3];
};

inline Mat3 identity() {
  Mat3 r{};
  for (int i = 0; i < 3; i++) r.m[i][i] = 1.0;
  return r;
}

inline Mat3 mul(const Mat3 &a, const Mat3 &b) {
  Mat3 r{};
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++)
      for (int k = 0; k < 3; k++) r.m[i][j] += a.m[i][k] * b.m[k][j];
  return r;
}

inline Mat3 transpose(const Mat3 &a) {
  Mat3 r{};
  for (int i = 0; i < 3; i++)
    for (int j = 0; j < 3; j++) r.m[i][j] = a.m[j][i];
  return r;
}

// Uniformly random rotation from a random unit quaternion.
inline Mat3 random_rotation(Rng &r) {
  double q[4], n = 0;
  for (double &x : q) {
    x = r.gauss();
    n += x * x;
  }
  n = std::sqrt(n);
  const double w = q[0] / n, x = q[1] / n, y = q[2] / n, z = q[3] / n;
  Mat3 m{{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
          {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
          {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}}};
  return m;
}

// Rotation about z by `deg` degrees.
inline Mat3 rotation_z(double deg) {
  const double c = std::cos(deg * M_PI / 180), s = std::sin(deg * M_PI / 180);
  Mat3 m{{{c, -s, 0}, {s, c, 0}, {0, 0, 1}}};
  return m;
}

struct Truth {
  Mat3 a;        // symmetric positive definite soft iron times the field, counts
  double b[3];   // hard iron, counts
  double field;  // geometric-mean radius det(A)^(1/3), counts
};

// A = field * R diag(s) R^T with the scales s normalised to product 1.
inline Truth make_truth(double field, const double scales[3], const Mat3 &rot, const double b[3]) {
  const double g = std::cbrt(scales[0] * scales[1] * scales[2]);
  Mat3 d{};
  for (int i = 0; i < 3; i++) d.m[i][i] = field * scales[i] / g;
  Truth t;
  t.a = mul(mul(rot, d), transpose(rot));
  for (int i = 0; i < 3; i++) t.b[i] = b[i];
  t.field = field;
  return t;
}

struct Sample {
  int16_t x, y, z;
};

// Unit field directions: all over the sphere, yaw only (a level board
// turned about z: constant z component sin(inclination)), or a band of
// +-30 degrees about the equator (|z| <= 1/2).
enum class Pattern { kSphere, kYaw, kBand };

inline void direction(Rng &r, Pattern p, double h[3]) {
  if (p == Pattern::kYaw) {
    const double inc = 60.0 * M_PI / 180, psi = r.range(0, 2 * M_PI);
    h[0] = std::cos(inc) * std::cos(psi);
    h[1] = std::cos(inc) * std::sin(psi);
    h[2] = std::sin(inc);
    return;
  }
  do {
    double n = 0;
    for (int i = 0; i < 3; i++) {
      h[i] = r.gauss();
      n += h[i] * h[i];
    }
    n = std::sqrt(n);
    for (int i = 0; i < 3; i++) h[i] /= n;
  } while (p == Pattern::kBand && std::fabs(h[2]) > 0.5);
}

inline std::vector<Sample> samples(const Truth &t, int n, double noise, Rng &r,
                                   Pattern p = Pattern::kSphere) {
  std::vector<Sample> v;
  for (int k = 0; k < n; k++) {
    double h[3], m[3];
    direction(r, p, h);
    for (int i = 0; i < 3; i++) {
      m[i] = t.b[i] + noise * t.field * r.gauss();
      for (int j = 0; j < 3; j++) m[i] += t.a.m[i][j] * h[j];
    }
    v.push_back({static_cast<int16_t>(std::lrint(m[0])), static_cast<int16_t>(std::lrint(m[1])),
                 static_cast<int16_t>(std::lrint(m[2]))});
  }
  return v;
}

}  // namespace synth

#endif  // TEST_FIT_SYNTH_H
