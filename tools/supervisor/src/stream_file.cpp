#include "dservo/supervisor/stream_file.hpp"

#include <cmath>
#include <cstdlib>
#include <map>
#include <sstream>

#include "dservo/input/input.hpp"
#include "dservo/protocol/system.hpp"

namespace dservo::supervisor {
namespace {

namespace sys = dservo::protocol::system;

std::string num(double x) {
  std::ostringstream s;
  s.precision(10);
  s << x;
  return s.str();
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

// The column that keeps a knot from being at rest.
std::string rest_column(int joint, const Knot& k) {
  return (k.qd_rad_s != 0 ? "qd" : "qdd") + std::to_string(joint) + (k.qd_rad_s != 0 ? "_rad_s" : "_rad_s2");
}

// What a knot column is: which joint rank, which field, and the range the protocol carries.
struct Column {
  std::size_t rank = 0;
  int field = 0;  // 0 q, 1 q', 2 q'', 3 tau
};

}  // namespace

StreamFileResult parse_stream_file(const std::string& text, const std::string& file, const std::vector<int>& joints,
                                   uint8_t period_ms, uint32_t torque_lsb_uNm, StreamPlan& out) {
  // The largest magnitude each field carries (symmetric: the negative extreme is not sent).
  const double torque_max = 32767.0 * static_cast<double>(torque_lsb_uNm) * 1e-6;
  const double limit[4] = {2147483647e-7, 2147483647e-6, 32767e-3, torque_max};
  const char* const unit[4] = {"rad", "rad/s", "rad/s^2", "N m"};
  const double period_s = period_ms * 1e-3;
  int n = 0;
  auto fail = [&](const std::string& column, const std::string& what) {
    return StreamFileResult{false, file + ":" + std::to_string(n) + ": " + column + ": " + what, ""};
  };
  if (period_ms == 0 || !sys::torque_lsb_valid(torque_lsb_uNm)) {
    return {false, file + ": the knot period (1..240 ms, a divisor of 240) or the torque LSB (1..1000000 uN m) is out of range", ""};
  }
  std::map<std::string, Column> wanted;
  for (std::size_t r = 0; r < joints.size(); ++r) {
    const std::string j = std::to_string(joints[r]);
    wanted["q" + j + "_rad"] = {r, 0};
    wanted["qd" + j + "_rad_s"] = {r, 1};
    wanted["qdd" + j + "_rad_s2"] = {r, 2};
    wanted["tau" + j + "_Nm"] = {r, 3};
  }
  std::vector<std::string> head;
  std::vector<int> col_of;  // per header cell: index into `columns`, -1 for t_s
  std::vector<Column> columns;
  std::string torque_column;
  StreamPlan plan;
  plan.period = period_ms;
  plan.torque_lsb_uNm = torque_lsb_uNm;
  std::istringstream in(text);
  std::string line;
  int last_line = 0;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> cells = split(line);
    if (head.empty()) {
      head = cells;
      bool have_t = false;
      for (const std::string& h : head) {
        if (h == "t_s") {
          if (have_t) return fail("header", "t_s appears twice");
          have_t = true;
          col_of.push_back(-1);
          continue;
        }
        const auto w = wanted.find(h);
        if (w == wanted.end()) {
          return fail("header", "'" + input::excerpt(h) +
                                    "' is not a column of this stream: t_s, and per joint j of --joints "
                                    "q{j}_rad, qd{j}_rad_s, qdd{j}_rad_s2, tau{j}_Nm (optional)");
        }
        for (const Column& c : columns) {
          if (c.rank == w->second.rank && c.field == w->second.field) return fail("header", h + " appears twice");
        }
        if (w->second.field == 3 && torque_column.empty()) torque_column = h;
        col_of.push_back(static_cast<int>(columns.size()));
        columns.push_back(w->second);
      }
      if (!have_t) return fail("header", "no t_s column");
      for (const auto& [name, c] : wanted) {
        if (c.field == 3) continue;
        bool found = false;
        for (const Column& k : columns) found = found || (k.rank == c.rank && k.field == c.field);
        if (!found) return fail("header", "no " + name + " column (every joint of --joints needs q, qd and qdd)");
      }
      continue;
    }
    if (cells.size() != head.size()) {
      return fail("row", std::to_string(cells.size()) + " cells for the header's " + std::to_string(head.size()));
    }
    std::vector<Knot> row(joints.size());
    for (std::size_t i = 0; i < cells.size(); ++i) {
      char* end = nullptr;
      const double v = std::strtod(cells[i].c_str(), &end);
      if (cells[i].empty() || *end != '\0' || !std::isfinite(v)) {
        return fail(head[i], "'" + input::excerpt(cells[i]) + "' is not a finite number");
      }
      if (col_of[i] < 0) {
        const double expect = static_cast<double>(plan.knots.size()) * period_s;
        if (std::fabs(v - expect) > 1e-6 * period_s + 1e-12 * std::fabs(expect)) {
          return fail("t_s", num(v) + " must be row index x knot period = " + num(expect) + " s (one row every " +
                                 num(period_s) + " s, --knot-period-ms)");
        }
        continue;
      }
      const Column& c = columns[static_cast<std::size_t>(col_of[i])];
      if (!(std::fabs(v) <= limit[c.field])) {
        return fail(head[i], num(v) + " outside the range the protocol carries, [" + num(-limit[c.field]) + ", " +
                                 num(limit[c.field]) + "] " + unit[c.field]);
      }
      Knot& k = row[c.rank];
      (c.field == 0 ? k.q_rad : c.field == 1 ? k.qd_rad_s : c.field == 2 ? k.qdd_rad_s2 : k.torque_Nm) = v;
    }
    if (plan.knots.empty()) {
      for (std::size_t r = 0; r < row.size(); ++r) {
        if (row[r].qd_rad_s != 0 || row[r].qdd_rad_s2 != 0) {
          return fail(rest_column(joints[r], row[r]),
                      "the first row must be at rest (q' and q'' exactly 0): the joints take the stream from holding");
        }
      }
    }
    if (plan.knots.size() >= 10000000) return fail("row", "more than 1e7 knots");
    plan.knots.push_back(std::move(row));
    last_line = n;
  }
  if (head.empty()) return {false, file + ":1: header: missing (t_s,q{j}_rad,qd{j}_rad_s,qdd{j}_rad_s2,...)", ""};
  if (plan.knots.size() < 2) return fail("row", "fewer than two knots (the stream's first and last row)");
  n = last_line;
  const std::vector<Knot>& last = plan.knots.back();
  for (std::size_t r = 0; r < last.size(); ++r) {
    if (last[r].qd_rad_s != 0 || last[r].qdd_rad_s2 != 0) {
      return fail(rest_column(joints[r], last[r]),
                  "the last row must be at rest (q' and q'' exactly 0): the joints hold after the stream");
    }
  }
  out = std::move(plan);
  return {true, "", torque_column};
}

}  // namespace dservo::supervisor
