// Scalar types of the control core: float/double, and saturating Q-format fixed point.
//
// Every control law in this folder is written once, as a template over a "scalar set" S
// (FloatScalars<float>, FloatScalars<double> or FixedScalars). A scalar set names one type per
// kind of signal (angle, rate, acceleration, jerk, voltage, torque, gain, integrator). In the
// float sets they are all the same floating-point type; in the fixed set each signal has its
// own Q format, chosen from the range the signal must cover (see FixedScalars). Arithmetic
// that changes format is explicit: mul<Out>(a, b) and convert<Out>(x). In fixed point every
// operation rounds to nearest and saturates at the limits of its result format: it never
// wraps.
//
// Freestanding: no heap, no exceptions, no I/O; <cstdint> and <type_traits> only.
#pragma once

#include <cstdint>
#include <type_traits>

namespace dservo::control {

namespace detail {

constexpr int32_t sat32(int64_t v) {
  return v > INT32_MAX ? INT32_MAX : (v < INT32_MIN ? INT32_MIN : static_cast<int32_t>(v));
}

// v * 2^-r rounded to nearest (ties toward +inf) for r > 0, v * 2^|r| saturated for r <= 0.
// Right shifts of negative values are arithmetic on every compiler this project supports
// (GCC and Clang define it; C++20 requires it).
constexpr int64_t shift_round_sat(int64_t v, int r) {
  if (r > 0) {
    if (r >= 63) return 0;
    const int64_t half = int64_t{1} << (r - 1);
    // v + half cannot overflow unless v is within 2^(r-1) of INT64_MAX; saturate that case.
    if (v > INT64_MAX - half) return INT64_MAX >> r;
    return (v + half) >> r;
  }
  const int l = -r;
  if (l == 0) return v;
  if (l >= 63) return v > 0 ? INT64_MAX : (v < 0 ? INT64_MIN : 0);
  const int64_t lim = INT64_MAX >> l;
  if (v > lim) return INT64_MAX;
  if (v < -lim) return INT64_MIN;
  return v * (int64_t{1} << l);
}

constexpr int64_t sat_add64(int64_t a, int64_t b) {
  int64_t r = 0;
  if (__builtin_add_overflow(a, b, &r)) return a > 0 ? INT64_MAX : INT64_MIN;
  return r;
}

}  // namespace detail

// Signed fixed point with F fractional bits in a Raw (int32_t or int64_t) word:
// value = raw * 2^-F. Q<19> is Q12.19: range [-4096, 4096), LSB 1.9e-6.
template <int F, class Raw = int32_t>
struct Q {
  static_assert(std::is_same_v<Raw, int32_t> || std::is_same_v<Raw, int64_t>);
  static_assert(F >= 0 && F < static_cast<int>(sizeof(Raw) * 8) - 1);
  static constexpr int kFracBits = F;
  static constexpr bool kWide = std::is_same_v<Raw, int64_t>;
  using raw_type = Raw;

  Raw raw = 0;

  static constexpr double lsb() { return 1.0 / static_cast<double>(int64_t{1} << F); }
  static constexpr Q from_raw(Raw r) {
    Q q;
    q.raw = r;
    return q;
  }
  static constexpr Q max() { return from_raw(kWide ? Raw(INT64_MAX) : Raw(INT32_MAX)); }
  static constexpr Q min() { return from_raw(kWide ? Raw(INT64_MIN) : Raw(INT32_MIN)); }
  static constexpr double max_value() { return static_cast<double>(max().raw) * lsb(); }

  // Saturating conversion from a real number (configuration time and inputs). NaN gives 0:
  // callers that must reject NaN check before converting (see is_finite()).
  static constexpr Q from_double(double x) {
    if (!(x == x)) return Q{};
    const double scaled = x * static_cast<double>(int64_t{1} << F);
    const double hi = kWide ? 9.2233720368547748e18 : 2147483647.0;
    const double lo = kWide ? -9.2233720368547758e18 : -2147483648.0;
    if (scaled >= hi) return max();
    if (scaled <= lo) return min();
    const double r = scaled >= 0 ? scaled + 0.5 : scaled - 0.5;
    return from_raw(static_cast<Raw>(r));
  }
  constexpr double to_double() const { return static_cast<double>(raw) * lsb(); }
  constexpr float to_float() const { return static_cast<float>(to_double()); }

  friend constexpr Q operator+(Q a, Q b) {
    if constexpr (kWide) {
      return from_raw(detail::sat_add64(a.raw, b.raw));
    } else {
      return from_raw(detail::sat32(int64_t{a.raw} + int64_t{b.raw}));
    }
  }
  friend constexpr Q operator-(Q a, Q b) {
    if constexpr (kWide) {
      if (b.raw == INT64_MIN) return a.raw >= 0 ? max() : from_raw(a.raw - INT64_MIN);
      return from_raw(detail::sat_add64(a.raw, -b.raw));
    } else {
      return from_raw(detail::sat32(int64_t{a.raw} - int64_t{b.raw}));
    }
  }
  friend constexpr Q operator-(Q a) { return Q{} - a; }
  Q& operator+=(Q b) { return *this = *this + b; }
  Q& operator-=(Q b) { return *this = *this - b; }
  friend constexpr bool operator<(Q a, Q b) { return a.raw < b.raw; }
  friend constexpr bool operator>(Q a, Q b) { return a.raw > b.raw; }
  friend constexpr bool operator<=(Q a, Q b) { return a.raw <= b.raw; }
  friend constexpr bool operator>=(Q a, Q b) { return a.raw >= b.raw; }
  friend constexpr bool operator==(Q a, Q b) { return a.raw == b.raw; }
  friend constexpr bool operator!=(Q a, Q b) { return a.raw != b.raw; }
};

template <int F>
using Q64 = Q<F, int64_t>;

// A gain in fixed point: a 32-bit mantissa with its own binary exponent, chosen once at
// configuration time so that every gain keeps 31 significant bits whatever its magnitude
// (designed gains span 1e-4 .. 1e6). value = mant * 2^-shift.
struct QGain {
  int32_t mant = 0;
  int32_t shift = 0;

  // The exponent range: |value| in [2^30 * 2^-kMaxShift, (2^31 - 1) * 2^kMaxShift], about
  // [6.2e-52, 3.4e69]. from_double saturates beyond it (inf included) and flushes below it
  // toward 0; NaN gives 0. Configuration code refuses such values before converting them
  // (make_servo_config), so saturation is the last line, never the design.
  static constexpr int kMaxShift = 200;
  static constexpr double max_value() {
    double v = 2147483647.0;
    for (int i = 0; i < kMaxShift; ++i) v *= 2.0;
    return v;
  }
  static constexpr double min_normal() {
    double v = 1073741824.0;
    for (int i = 0; i < kMaxShift; ++i) v *= 0.5;
    return v;
  }

  static constexpr QGain from_double(double g) {
    QGain q;
    if (!(g == g) || g == 0.0) return q;
    double m = g < 0 ? -g : g;
    int s = 0;
    // Normalise m into [2^30, 2^31): 31 significant bits, sign kept separately.
    while (m < 1073741824.0 && s < kMaxShift) {
      m *= 2.0;
      ++s;
    }
    while (m >= 2147483648.0 && s > -kMaxShift) {
      m *= 0.5;
      --s;
    }
    if (m >= 2147483648.0) {  // beyond the exponent range (or inf): saturate, never convert
      q.mant = g < 0 ? -INT32_MAX : INT32_MAX;
      q.shift = s;
      return q;
    }
    int64_t r = static_cast<int64_t>(m + 0.5);
    if (r > INT32_MAX) {  // rounding carried into bit 31
      r >>= 1;
      --s;
    }
    q.mant = static_cast<int32_t>(g < 0 ? -r : r);
    q.shift = s;
    return q;
  }
  constexpr double to_double() const {
    double v = static_cast<double>(mant);
    int s = shift;
    while (s > 0) {
      v *= 0.5;
      --s;
    }
    while (s < 0) {
      v *= 2.0;
      ++s;
    }
    return v;
  }
};

template <class T>
struct is_fixed : std::false_type {};
template <int F, class Raw>
struct is_fixed<Q<F, Raw>> : std::true_type {};
template <class T>
inline constexpr bool is_fixed_v = is_fixed<T>::value;

namespace detail {

template <class Out, int Fa, int Fb>
constexpr Out qmul(Q<Fa> a, Q<Fb> b) {
  const int64_t p = int64_t{a.raw} * int64_t{b.raw};
  const int64_t r = shift_round_sat(p, Fa + Fb - Out::kFracBits);
  if constexpr (Out::kWide) {
    return Out::from_raw(r);
  } else {
    return Out::from_raw(sat32(r));
  }
}

template <class Out, int F>
constexpr Out qmul(QGain g, Q<F> x) {
  const int64_t p = int64_t{g.mant} * int64_t{x.raw};
  const int64_t r = shift_round_sat(p, g.shift + F - Out::kFracBits);
  if constexpr (Out::kWide) {
    return Out::from_raw(r);
  } else {
    return Out::from_raw(sat32(r));
  }
}

}  // namespace detail

// mul<Out>(a, b): the product a*b in the type Out. Float: plain multiplication. Fixed: exact
// 64-bit product, rounded to Out's format and saturated.
template <class Out, class A, class B>
constexpr Out mul(A a, B b) {
  if constexpr (std::is_floating_point_v<Out>) {
    static_assert(std::is_floating_point_v<A> && std::is_floating_point_v<B>);
    return static_cast<Out>(a * b);
  } else if constexpr (std::is_same_v<B, QGain>) {
    return detail::qmul<Out>(b, a);
  } else {
    return detail::qmul<Out>(a, b);
  }
}

// convert<Out>(x): the same value in another format (rounded, saturated).
template <class Out, class In>
constexpr Out convert(In x) {
  if constexpr (std::is_floating_point_v<Out>) {
    static_assert(std::is_floating_point_v<In>);
    return static_cast<Out>(x);
  } else {
    const int64_t r = detail::shift_round_sat(static_cast<int64_t>(x.raw),
                                              In::kFracBits - Out::kFracBits);
    if constexpr (Out::kWide) {
      return Out::from_raw(r);
    } else {
      return Out::from_raw(detail::sat32(r));
    }
  }
}

// from_real<T>(x): a configuration value or a measurement into the type T.
template <class T>
constexpr T from_real(double x) {
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<T>(x);
  } else {
    return T::from_double(x);
  }
}

template <class T>
constexpr double to_real(T x) {
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<double>(x);
  } else {
    return x.to_double();
  }
}

template <class T>
constexpr T clamp(T x, T lo, T hi) {
  return x < lo ? lo : (hi < x ? hi : x);
}
template <class T>
constexpr T max_of(T a, T b) {
  return a < b ? b : a;
}
template <class T>
constexpr T min_of(T a, T b) {
  return b < a ? b : a;
}

constexpr bool is_finite(double x) { return x == x && x - x == 0.0; }

// Floating-point scalar sets: every signal in R. The float set is the reference that the
// fixed set is tested against.
template <class R>
struct FloatScalars {
  static_assert(std::is_floating_point_v<R>);
  using real = R;
  using angle = R;   // rad (motor side)
  using rate = R;    // rad/s
  using accel = R;   // rad/s^2
  using jerk = R;    // rad/s^3
  using volt = R;    // V (amplifier input v_c)
  using torque = R;  // N m (motor side)
  using gain = R;
  using volt_acc = R;  // PI integrator state, V
  using angle_acc = R;   // state variable filter position state, rad
  using angle_fine = R;  // small angle differences (filter lag), rad
  static constexpr bool kFixed = false;
};

// The fixed-point set. Formats from the ranges the signals must cover (motor side, after the
// gear; k_r up to about 150):
//   angle  Q12.19  +-4096 rad      LSB 1.9e-6 rad   (+-650 motor turns; encoder LSB is 1e-4)
//   rate   Q14.17  +-16384 rad/s   LSB 7.6e-6 rad/s (motors run below 600 rad/s)
//   accel  Q19.12  +-5.2e5 rad/s2  LSB 2.4e-4 rad/s2
//   jerk   Q23.8   +-8.4e6 rad/s3  LSB 3.9e-3 rad/s3
//   volt   Q11.20  +-2048 V        LSB 9.5e-7 V     (the textbook drive needs about 500 V)
//   torque Q11.20  +-2048 N m      LSB 9.5e-7 N m
//   gain   QGain   31-bit mantissa with its own exponent
//   volt_acc Q23.40 in 64 bits: the PI integrator, so that increments K*Ts*e far below the
//            voltage LSB still accumulate (no dead zone in the integral action)
//   angle_acc Q23.40 in 64 bits: the state variable filter's position state, and
//   angle_fine Q5.26 (+-32 rad, LSB 1.5e-8 rad): its lag theta - theta_f. The filter's
//            acceleration is omega_nf^2 (theta - theta_f): at omega_nf = 200 rad/s one angle
//            LSB would be 0.08 rad/s^2, 300 acceleration LSBs; one angle_fine LSB is 6e-4.
struct FixedScalars {
  using real = float;
  using angle = Q<19>;
  using rate = Q<17>;
  using accel = Q<12>;
  using jerk = Q<8>;
  using volt = Q<20>;
  using torque = Q<20>;
  using gain = QGain;
  using volt_acc = Q64<40>;
  using angle_acc = Q64<40>;
  using angle_fine = Q<26>;
  static constexpr bool kFixed = true;
};

template <class S>
inline constexpr bool is_fixed_set_v = S::kFixed;

}  // namespace dservo::control
