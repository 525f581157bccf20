// The outcome of a run: did every joint come through clean, or as the scenario expects?
//
// A run fails (kRunJointFailed) when a joint, during the run's cycles:
//  - faulted (its firmware's summary lists a fault kind, or its drive faulted) where the
//    scenario expects no fault of that kind for that joint;
//  - lagged: more late commands (real time) or missed cycles (lockstep; the simulator's count,
//    and the SYNCs its firmware skipped) than `expect:` allows (default 0);
//  - ended disabled (its drive not in Operation enabled at the end) without an expected fault
//    of that joint;
//  - left no summary;
// or when an expected fault did not come, or came outside its window (the first cycle of the
// earliest of its kinds). Faults after the simulator's last cycle are the end of the run and
// are listed only. EMCYs are listed, not judged on their own: a fault of the joint sends one,
// and so does a drive that rejects a frame it never acts on (counted, tolerated). A process
// that failed makes it kRunProcessFailed whatever the joints did.
#include <fmt/format.h>

#include <algorithm>

#include "run.hpp"

namespace dservo::tools {
namespace {

bool among(const std::vector<std::string>& kinds, const std::string& k) {
  return std::find(kinds.begin(), kinds.end(), k) != kinds.end();
}

std::string kinds_text(const std::vector<std::string>& kinds) {
  std::string t;
  for (const std::string& k : kinds) t += (t.empty() ? "" : " or ") + k;
  return t;
}

std::string cycle_text(long c) { return c >= 0 ? fmt::format("cycle {}", c) : std::string("an unknown cycle"); }

}  // namespace

Outcome judge(const Scenario& s, const RunResult& r) {
  Outcome o;
  const Expectation& x = s.expect;
  for (const JointResult& j : r.joints) {
    std::vector<const ExpectedFault*> mine;
    for (const ExpectedFault& e : x.faults) {
      if (e.joint == j.joint) mine.push_back(&e);
    }
    const bool fault_expected = !mine.empty();
    const std::string who = fmt::format("joint {}", j.joint);
    bool reported = false;
    for (const FaultRecord& f : j.faults) {
      if (f.after_run) continue;
      bool explained = false;
      for (const ExpectedFault* e : mine) explained |= among(e->kinds, f.kind);
      // The drive's own fault follows the joint's expected fault (a drive fault injected, a
      // drive that timed out its commands after the joint's stop).
      if (f.source == "drive") explained |= fault_expected;
      if (!explained) {
        o.problems.push_back(fmt::format("{}: {} {} at {}{}", who, f.source == "drive" ? "its drive faulted:" : "fault", f.kind,
                                         cycle_text(f.first_cycle), x.faults.empty() ? "" : " (not expected)"));
        reported = true;
      }
    }
    // What began it, where the firmware knows: an NMT command from another node.
    if (reported) {
      for (const std::string& n : j.nmt_stops) o.problems.push_back(fmt::format("{}: its stop began with an {}", who, n));
    }
    for (const ExpectedFault* e : mine) {
      long first = -1;
      bool came = false;
      for (const FaultRecord& f : j.faults) {
        if (f.after_run || f.source != "joint" || !among(e->kinds, f.kind)) continue;
        if (!came || (f.first_cycle >= 0 && (first < 0 || f.first_cycle < first))) first = f.first_cycle;
        came = true;
      }
      if (!came) {
        o.problems.push_back(fmt::format("{}: the expected fault {} in cycles [{}, {}] did not come", who, kinds_text(e->kinds),
                                         e->first_cycle, e->last_cycle));
      } else if (first < e->first_cycle || first > e->last_cycle) {
        o.problems.push_back(fmt::format("{}: fault {} at {}, expected in cycles [{}, {}]", who, kinds_text(e->kinds),
                                         cycle_text(first), e->first_cycle, e->last_cycle));
      } else {
        o.met.push_back(fmt::format("{}: {} at cycle {} (expected in [{}, {}])", who, kinds_text(e->kinds), first,
                                    e->first_cycle, e->last_cycle));
      }
    }
    if (j.late_commands > x.late_commands_max) {
      o.problems.push_back(fmt::format("{}: lagged: {} late commands (its drive had no new command in the cycle; allowed {})", who,
                                       j.late_commands, x.late_commands_max));
    }
    const long missed = std::max(j.missed_cycles, j.joint_missed_cycles);
    if (missed > x.missed_cycles_max) {
      o.problems.push_back(fmt::format("{}: lagged: {} missed cycles ({} closed at the deadline without its command, {} SYNCs its firmware skipped; allowed {})",
                                       who, missed, j.missed_cycles, j.joint_missed_cycles, x.missed_cycles_max));
    }
    if (!fault_expected && j.ended_disabled) {
      o.problems.push_back(fmt::format("{}: ended disabled (its drive in CiA 402 state {}, not Operation enabled)", who, j.final_drive_state));
    }
    if (!j.firmware_summary && !r.failure.failed) o.problems.push_back(who + ": its firmware wrote no summary");
  }
  if (!r.sim_summary && !r.failure.failed) o.problems.push_back("the simulator wrote no summary");
  if (r.failure.failed || r.interrupted) {
    o.status = kRunProcessFailed;
  } else if (!o.problems.empty()) {
    o.status = kRunJointFailed;
  }
  return o;
}

}  // namespace dservo::tools
