// The disturbance feedforward table reader (parse_disturbance_table): any text is accepted
// with one finite row per control cycle within the documented range, or refused with
// "FILE:LINE: FIELD: ..." quoting at most a short printable excerpt, the output untouched.
#include "config.hpp"
#include "fuzz_support.hpp"

namespace app = dservo::app;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  // The first byte picks the period (the table's time column depends on it).
  const double periods[] = {1e-4, 1e-3, 2.5e-3, 0.1};
  const double period = periods[data[0] % 4];
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  std::vector<double> out = {42.0};
  const app::ConfigResult r = app::parse_disturbance_table(text, "t.csv", period, out);
  if (!r.ok) {
    FUZZ_CHECK(dservo::fuzz::names_file_line_field(r.error, "t.csv"), "error: %s", r.error.c_str());
    FUZZ_CHECK(out.size() == 1 && out[0] == 42.0, "output written on failure");
    FUZZ_CHECK(r.error.size() < 300, "error of %zu characters", r.error.size());
    for (char ch : r.error) {
      const auto u = static_cast<unsigned char>(ch);
      FUZZ_CHECK(u >= 0x20 && u < 0x7F, "unprintable byte 0x%02x in the message", u);
    }
    return 0;
  }
  FUZZ_CHECK(!out.empty(), "accepted without rows");
  for (double d : out) FUZZ_CHECK(app::range::kDisturbance_Nm.contains(d), "row value %g", d);
  return 0;
}
