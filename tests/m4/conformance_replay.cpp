// Replays the conformance vectors (conformance.hpp) through this target's servo_apply and
// counts every step whose v_c, theta_i or flags differ from the host's in any bit.
// Usage: conformance_replay [FILE]   (default conformance.bin; on the Cortex-M4F the file is
// read through semihosting, relative to the emulator's working directory).
// Exit status: 0 all steps match, 1 a mismatch, 2 the file is missing or malformed.
#include <cstdio>
#include <cstring>
#include <type_traits>

#include "conformance.hpp"

namespace {

using namespace dservo;
using namespace dservo::conformance;

std::FILE* g_in = nullptr;

bool read(void* dst, std::size_t n) {
  return std::fread(dst, 1, n, g_in) == n;
}

template <class T>
double show(const T& v) {
  return control::to_real(v);
}

// Returns the number of mismatching steps, or -1 when the file is malformed.
template <class S>
long replay(const CaseHeader& h) {
  using Sz = Sizes<S>;
  static_assert(std::is_trivially_copyable_v<control::ServoConfig<S>>);
  static_assert(std::is_trivially_copyable_v<control::ServoInput<S>>);
  if (h.config_size != Sz::config || h.input_size != Sz::input || h.volt_size != Sz::volt ||
      h.angle_size != Sz::angle) {
    std::printf("%s: layout differs (config %u/%u, input %u/%u bytes: host/target)\n", h.name,
                static_cast<unsigned>(h.config_size), static_cast<unsigned>(Sz::config),
                static_cast<unsigned>(h.input_size), static_cast<unsigned>(Sz::input));
    return -1;
  }
  // Static: the configuration and state of one joint live in .bss, as on a board.
  static control::ServoConfig<S> cfg;
  static control::ServoState<S> st;
  typename S::angle theta0{};
  typename S::volt v0{};
  if (!read(&cfg, sizeof cfg) || !read(&theta0, sizeof theta0) || !read(&v0, sizeof v0)) return -1;
  control::servo_reset(cfg, st, theta0, v0);
  long bad = 0;
  for (std::uint32_t k = 0; k < h.steps; ++k) {
    control::ServoInput<S> in;
    typename S::volt v_exp{};
    typename S::angle th_exp{};
    std::uint8_t flags_exp = 0;
    if (!read(&in, sizeof in) || !read(&v_exp, sizeof v_exp) || !read(&th_exp, sizeof th_exp) ||
        !read(&flags_exp, 1)) {
      return -1;
    }
    const control::ServoOutput<S> out = control::servo_apply(cfg, st, in);
    const std::uint8_t flags =
        static_cast<std::uint8_t>((out.saturated ? 1u : 0u) | (out.valid ? 2u : 0u));
    if (std::memcmp(&out.v_c_V, &v_exp, sizeof v_exp) != 0 ||
        std::memcmp(&out.theta_i_rad, &th_exp, sizeof th_exp) != 0 || flags != flags_exp) {
      if (bad < 3) {
        std::printf("%s: step %u: v_c %.9g (host %.9g), theta_i %.9g (host %.9g), flags %u (host %u)\n",
                    h.name, static_cast<unsigned>(k), show(out.v_c_V), show(v_exp),
                    show(out.theta_i_rad), show(th_exp), static_cast<unsigned>(flags),
                    static_cast<unsigned>(flags_exp));
      }
      ++bad;
    }
  }
  return bad;
}

}  // namespace

int main(int argc, char** argv) {
  const char* path = argc > 1 ? argv[1] : "conformance.bin";
  g_in = std::fopen(path, "rb");
  if (!g_in) {
    std::printf("conformance: cannot open %s\n", path);
    return 2;
  }
  FileHeader fh{};
  if (!read(&fh, sizeof fh) || fh.magic != kMagic || fh.version != kVersion) {
    std::printf("conformance: %s is not a version %u vector file\n", path,
                static_cast<unsigned>(kVersion));
    return 2;
  }
  long total_bad = 0, steps = 0;
  for (std::uint32_t c = 0; c < fh.cases; ++c) {
    CaseHeader h{};
    if (!read(&h, sizeof h)) return 2;
    h.name[sizeof h.name - 1] = '\0';
    long bad = -1;
    switch (static_cast<ScalarSet>(h.scalar)) {
      case ScalarSet::kFloat: bad = replay<control::FloatScalars<float>>(h); break;
      case ScalarSet::kDouble: bad = replay<control::FloatScalars<double>>(h); break;
      case ScalarSet::kFixed: bad = replay<control::FixedScalars>(h); break;
    }
    if (bad < 0) {
      std::printf("conformance: %s: malformed case\n", h.name);
      return 2;
    }
    std::printf("%-28s %5u steps  %s\n", h.name, static_cast<unsigned>(h.steps),
                bad ? "MISMATCH" : "bit for bit");
    total_bad += bad;
    steps += static_cast<long>(h.steps);
  }
  std::fclose(g_in);
  std::printf("conformance: %u cases, %ld steps, %ld mismatching\n",
              static_cast<unsigned>(fh.cases), steps, total_bad);
  return total_bad == 0 ? 0 : 1;
}
