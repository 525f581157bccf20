// What every harness uses: a reader that turns the fuzzer's bytes into values, and the check
// that stops the run with a message when an invariant breaks (independent of NDEBUG).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/frame.hpp"

#define FUZZ_CHECK(cond, ...)                                                   \
  do {                                                                          \
    if (!(cond)) {                                                              \
      std::fprintf(stderr, "invariant broken at %s:%d: %s\n", __FILE__, __LINE__, #cond); \
      std::fprintf(stderr, "  " __VA_ARGS__);                                   \
      std::fprintf(stderr, "\n");                                               \
      std::abort();                                                             \
    }                                                                           \
  } while (0)

namespace dservo::fuzz {

// Consumes the input front to back; past the end every value is 0.
class Bytes {
 public:
  Bytes(const uint8_t* data, std::size_t size) : p_(data), n_(size) {}
  bool empty() const { return n_ == 0; }
  std::size_t left() const { return n_; }
  uint8_t u8() {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  uint16_t u16() { return static_cast<uint16_t>(u8() | (u8() << 8)); }
  uint32_t u32() { return static_cast<uint32_t>(u16()) | (static_cast<uint32_t>(u16()) << 16); }
  uint64_t u64() { return static_cast<uint64_t>(u32()) | (static_cast<uint64_t>(u32()) << 32); }
  // A raw double: every bit pattern, NaN and infinities included.
  double raw_double() {
    const uint64_t b = u64();
    double d;
    std::memcpy(&d, &b, sizeof d);
    return d;
  }
  // Mostly log-uniform over [lo, hi] (lo > 0), sometimes a raw double: both the designed range
  // and every value a file could hold.
  double magnitude(double lo, double hi) {
    const uint8_t mode = u8();
    if (mode < 16) return raw_double();
    const double u = static_cast<double>(u16()) / 65535.0;
    const double v = lo * pow_frac(hi / lo, u);
    return mode < 24 ? -v : v;
  }
  // A frame: 11-bit id, length 0..9 (9 is invalid), 8 data bytes.
  protocol::Frame frame() {
    protocol::Frame f;
    f.id = u16() & 0x7FFu;
    f.len = static_cast<uint8_t>(u8() % 10u);
    for (auto& b : f.data) b = u8();
    return f;
  }
  std::string rest() {
    std::string s(reinterpret_cast<const char*>(p_), n_);
    p_ += n_;
    n_ = 0;
    return s;
  }

 private:
  static double pow_frac(double base, double u) {
    // base^u for u in [0, 1] by repeated square roots (Newton), enough for test inputs.
    double result = 1.0, root = base;
    for (int i = 0; i < 20; ++i) {
      root = sqrt_newton(root);
      u *= 2;
      if (u >= 1) {
        result *= root;
        u -= 1;
      }
    }
    return result;
  }
  static double sqrt_newton(double x) {
    double r = x > 1 ? x : 1;
    for (int i = 0; i < 100; ++i) {
      const double n = 0.5 * (r + x / r);
      if (n == r) break;
      r = n;
    }
    return r;
  }
  const uint8_t* p_;
  std::size_t n_;
};

// "FILE:LINE: FIELD..." with FILE as given, LINE digits and a non-empty rest.
inline bool names_file_line_field(const std::string& msg, const std::string& file) {
  if (msg.compare(0, file.size(), file) != 0) return false;
  std::size_t i = file.size();
  if (i >= msg.size() || msg[i] != ':') return false;
  ++i;
  const std::size_t digits = i;
  while (i < msg.size() && msg[i] >= '0' && msg[i] <= '9') ++i;
  if (i == digits || i + 2 >= msg.size() || msg[i] != ':' || msg[i + 1] != ' ') return false;
  return msg.size() > i + 2;
}

// E2E checker counters: every check counted (the total), and none ever going down.
inline uint64_t e2e_total(const protocol::E2ECounters& c) {
  return uint64_t{c.ok} + c.ok_some_lost + c.initial + c.repeated + c.wrong_sequence + c.wrong_crc +
         c.wrong_length + c.no_new_data + c.late;
}
inline void check_e2e_monotonic(const protocol::E2ECounters& a, const protocol::E2ECounters& b) {
  FUZZ_CHECK(b.ok >= a.ok && b.ok_some_lost >= a.ok_some_lost && b.lost_frames >= a.lost_frames &&
                 b.initial >= a.initial && b.repeated >= a.repeated && b.wrong_sequence >= a.wrong_sequence &&
                 b.wrong_crc >= a.wrong_crc && b.wrong_length >= a.wrong_length && b.no_new_data >= a.no_new_data && b.late >= a.late,
             "a counter went down");
}

}  // namespace dservo::fuzz
