// dservo-fw's telemetry rows against printf: every field as "%u" / "%.17g" / "%s" would write
// it (the format the rows had when snprintf wrote them, and that recordings of earlier builds
// hold), for doubles of every magnitude, sign, zero, subnormal, infinite and NaN.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "dservo/app/telemetry_writer.hpp"

namespace {

using dservo::joint::Telemetry;

std::string printf_row(const Telemetry& t) {
  char line[400];
  std::snprintf(line, sizeof line, "%u,%.17g,%.17g,%.17g,%.17g,%.17g,%s,%s,%u,%u,%d,%s,%s\n", t.cycle, t.t_s,
                t.q_d_rad, t.q_rad, t.e_rad, t.v_c_V, dservo::joint::to_string(t.node),
                dservo::joint::to_string(t.phase), static_cast<unsigned>(t.drive_state),
                static_cast<unsigned>(t.controlword), t.feedback_fresh ? 1 : 0, dservo::joint::to_string(t.fault),
                dservo::joint::to_string(t.reaction));
  return line;
}

TEST(TelemetryWriter, RowsAreWhatPrintfWrites) {
  std::vector<double> values = {0.0, -0.0, 1.0, -1.0, 0.1, 1e-4, 1e-5, 9.275, 123456789012345678.0, 1e16, 1e17,
                                std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::max(),
                                std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                                std::numeric_limits<double>::quiet_NaN()};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-10.0, 10.0);
  for (int i = 0; i < 4000; ++i) {
    const std::uint64_t bits = rng();
    double any;
    std::memcpy(&any, &bits, sizeof any);
    values.push_back(any);
    values.push_back(u(rng));
    values.push_back(u(rng) * 1e-7);
    values.push_back(std::round(u(rng) * 1000.0) / 1000.0);
  }
  const std::string path = ::testing::TempDir() + "telemetry_writer_test_" + std::to_string(::getpid()) + ".csv";
  std::string expected;
  {
    dservo::app::TelemetryWriter w;
    ASSERT_TRUE(w.open(path));
    for (std::size_t i = 0; i + 5 <= values.size(); i += 5) {
      Telemetry t;
      t.cycle = static_cast<std::uint32_t>(i * 977u);
      t.t_s = values[i];
      t.q_d_rad = values[i + 1];
      t.q_rad = values[i + 2];
      t.e_rad = values[i + 3];
      t.v_c_V = values[i + 4];
      t.controlword = static_cast<std::uint16_t>(i);
      t.feedback_fresh = (i % 2) == 0;
      w.row(t);
      expected += printf_row(t);
    }
    w.close();
  }
  std::ifstream in(path);
  std::string header;
  std::getline(in, header);
  std::stringstream rest;
  rest << in.rdbuf();
  std::remove(path.c_str());
  EXPECT_EQ(header.rfind("cycle,t_s,q_d_rad,", 0), 0u);
  ASSERT_EQ(rest.str().size(), expected.size());
  EXPECT_TRUE(rest.str() == expected) << "the rows differ from printf's";
}

}  // namespace
