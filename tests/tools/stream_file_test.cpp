// The stream file reader of `dservo stream` (tools/supervisor stream_file.hpp): what a good file
// gives, and for each kind of bad input, a message that names the file, the line, the column and
// the rule.
#include <gtest/gtest.h>

#include <string>

#include "dservo/supervisor/stream_file.hpp"

namespace {

using dservo::supervisor::parse_stream_file;
using dservo::supervisor::StreamPlan;

std::string error_of(const std::string& text, std::vector<int> joints = {1, 3}) {
  StreamPlan p;
  const auto r = parse_stream_file(text, "s.csv", joints, 4, 10000, p);
  EXPECT_FALSE(r.ok);
  return r.error;
}

const char* const kHead = "t_s,q1_rad,qd1_rad_s,qdd1_rad_s2,q3_rad,qd3_rad_s,qdd3_rad_s2,tau3_Nm\n";

TEST(StreamFile, ReadsEveryKnotOfEveryJointInColumnsOfAnyOrder) {
  const std::string text =
      "# a comment\n"
      "qd3_rad_s,t_s,q1_rad,qd1_rad_s,qdd1_rad_s2,q3_rad,qdd3_rad_s2,tau3_Nm\n"
      "0,0,0.1,0,0,-0.2,0,1.5\n"
      "0.5,0.004,0.11,0.2,3,-0.19,-4,1.25\n"
      "\n"
      "0,0.008,0.12,0,0,-0.18,0,1.0\r\n";
  StreamPlan p;
  const auto r = parse_stream_file(text, "s.csv", {1, 3}, 4, 10000, p);
  ASSERT_TRUE(r.ok) << r.error;
  ASSERT_EQ(p.knots.size(), 3u);
  ASSERT_EQ(p.knots[1].size(), 2u);
  EXPECT_EQ(p.period, 4);
  EXPECT_DOUBLE_EQ(p.knots[1][0].q_rad, 0.11);
  EXPECT_DOUBLE_EQ(p.knots[1][0].qd_rad_s, 0.2);
  EXPECT_DOUBLE_EQ(p.knots[1][0].qdd_rad_s2, 3);
  EXPECT_DOUBLE_EQ(p.knots[1][0].torque_Nm, 0);  // no tau1_Nm column: no offset
  EXPECT_DOUBLE_EQ(p.knots[1][1].q_rad, -0.19);
  EXPECT_DOUBLE_EQ(p.knots[1][1].qd_rad_s, 0.5);
  EXPECT_DOUBLE_EQ(p.knots[1][1].qdd_rad_s2, -4);
  EXPECT_DOUBLE_EQ(p.knots[1][1].torque_Nm, 1.25);
  EXPECT_DOUBLE_EQ(p.knots[2][1].torque_Nm, 1.0);
}

TEST(StreamFile, EachBadInputIsNamedWithItsLineColumnAndRule) {
  EXPECT_EQ(error_of(""), "s.csv:1: header: missing (t_s,q{j}_rad,qd{j}_rad_s,qdd{j}_rad_s2,...)");
  EXPECT_NE(error_of("t_s,q2_rad\n").find("s.csv:1: header: 'q2_rad' is not a column of this stream"),
            std::string::npos);
  EXPECT_NE(error_of("t_s,q1_rad,qd1_rad_s,qdd1_rad_s2\n").find("s.csv:1: header: no q3_rad column"),
            std::string::npos);
  EXPECT_NE(error_of("q1_rad,qd1_rad_s,qdd1_rad_s2,q3_rad,qd3_rad_s,qdd3_rad_s2\n").find("s.csv:1: header: no t_s column"),
            std::string::npos);
  const std::string h = kHead;
  EXPECT_EQ(error_of(h + "0,0,0,0,0,0,0,x\n"), "s.csv:2: tau3_Nm: 'x' is not a finite number");
  EXPECT_EQ(error_of(h + "0,0,0,0,0,0,0,nan\n"), "s.csv:2: tau3_Nm: 'nan' is not a finite number");
  EXPECT_EQ(error_of(h + "0,0,0,0,0,0,0\n"), "s.csv:2: row: 7 cells for the header's 8");
  EXPECT_EQ(error_of(h + "0,0,0,0,0,0,0,0\n0.005,0,0,0,0,0,0,0\n"),
            "s.csv:3: t_s: 0.005 must be row index x knot period = 0.004 s (one row every 0.004 s, --knot-period-ms)");
  EXPECT_EQ(error_of(h + "0,0,0,0,0,0,0,400\n"),
            "s.csv:2: tau3_Nm: 400 outside the range the protocol carries, [-327.67, 327.67] N m");
  EXPECT_EQ(error_of(h + "0,0,0,4,0,0,0,0\n"),
            "s.csv:2: qdd1_rad_s2: the first row must be at rest (q' and q'' exactly 0): the joints take the stream "
            "from holding");
  EXPECT_EQ(error_of(h + "0,0,0,0,0,0,0,0\n0.004,0,0,0,0,0.1,0,0\n"),
            "s.csv:3: qd3_rad_s: the last row must be at rest (q' and q'' exactly 0): the joints hold after the stream");
  EXPECT_EQ(error_of(h + "0,0,0,0,0,0,0,0\n"), "s.csv:2: row: fewer than two knots (the stream's first and last row)");
  EXPECT_NE(error_of("t_s,t_s\n").find("s.csv:1: header: t_s appears twice"), std::string::npos);
}

}  // namespace
