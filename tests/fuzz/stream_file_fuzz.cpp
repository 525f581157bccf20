// The stream file reader of `dservo stream` (parse_stream_file): any text is accepted as a
// stream the supervisor then takes (every row of every joint carried by the protocol, the first
// and last at rest), or refused with "FILE:LINE: COLUMN: ..." quoting at most a short printable
// excerpt, the output untouched.
#include "dservo/supervisor/stream_file.hpp"
#include "fuzz_support.hpp"

namespace sup = dservo::supervisor;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  // The first byte picks the joints and the knot period.
  const std::vector<int> joint_sets[] = {{1}, {1, 2, 3}, {2, 5}, {1, 2, 3, 4, 5, 6}};
  const uint8_t periods[] = {1, 4, 8, 240};
  const std::vector<int>& joints = joint_sets[data[0] & 3];
  const uint8_t period = periods[(data[0] >> 2) & 3];
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  sup::StreamPlan out;
  out.knots = {{sup::Knot{42.0, 0, 0, 0}}};
  const sup::StreamFileResult r = sup::parse_stream_file(text, "s.csv", joints, period, 10000, out);
  if (!r.ok) {
    FUZZ_CHECK(dservo::fuzz::names_file_line_field(r.error, "s.csv"), "error: %s", r.error.c_str());
    FUZZ_CHECK(out.knots.size() == 1 && out.knots[0].size() == 1 && out.knots[0][0].q_rad == 42.0,
               "output written on failure");
    FUZZ_CHECK(r.error.size() < 400, "error of %zu characters", r.error.size());
    for (char ch : r.error) {
      const auto u = static_cast<unsigned char>(ch);
      FUZZ_CHECK(u >= 0x20 && u < 0x7F, "unprintable byte 0x%02x in the message", u);
    }
    return 0;
  }
  FUZZ_CHECK(out.knots.size() >= 2, "accepted with %zu knots", out.knots.size());
  FUZZ_CHECK(out.period == period, "period %u", out.period);
  for (const auto& row : out.knots) FUZZ_CHECK(row.size() == joints.size(), "a row of %zu knots", row.size());
  // What the reader accepts, the supervisor takes.
  sup::SupervisorCore core(joints);
  core.at_sync(1);
  FUZZ_CHECK(core.stream(out), "the supervisor refused an accepted stream");
  return 0;
}
