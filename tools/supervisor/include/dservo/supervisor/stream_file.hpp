// The stream file of `dservo stream FILE.csv`: one CSV row per knot, every knot period, for the
// joints of the session, read into a StreamPlan (supervisor_core.hpp).
//
//   t_s,q1_rad,qd1_rad_s,qdd1_rad_s2,tau1_Nm,q2_rad,qd2_rad_s,qdd2_rad_s2,...
//
// A header row names the columns, in any order: t_s, and for each joint j of the session
// q{j}_rad, qd{j}_rad_s and qdd{j}_rad_s2 (the desired state that holds at the knot), and
// optionally tau{j}_Nm (the torque offset 0x60B2, joint side: the centralized feedforward; 0
// when absent). Lines that are empty or begin with '#' are skipped. Row i holds at t_s = i x the
// knot period (1e-6 of a period of tolerance). The first and the last row are at rest (every
// q' and q'' exactly 0): the joints take the stream from holding and hold after it. Every value
// is one the protocol carries (firmware/protocol README "Scaling").
//
// The first refused line ends the read with a message that names the file, the line, the
// column and the rule (exit status 2 of the command).
#pragma once

#include <string>
#include <vector>

#include "dservo/supervisor/supervisor_core.hpp"

namespace dservo::supervisor {

struct StreamFileResult {
  bool ok = false;
  std::string error;  // "FILE:LINE: COLUMN: what is wrong and what is allowed"
  std::string torque_column;  // the first tau{j}_Nm column of the header ("" when none)
};

// `text` is the file's content, `file` its name for the messages; `joints` the session's
// joints in rank order. On success `out` has one row of knots per line, `out.period` and
// `out.torque_lsb_uNm` as given.
StreamFileResult parse_stream_file(const std::string& text, const std::string& file, const std::vector<int>& joints,
                                   uint8_t period_ms, uint32_t torque_lsb_uNm, StreamPlan& out);

}  // namespace dservo::supervisor
