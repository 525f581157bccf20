// Faults the simulator injects into its own drives and plant (not the bus: the broker's
// --fault does that), each at a cycle of the run, for testing a joint's supervision:
//
//   frozen_encoder:joint=J,cycle=C,cycles=N   the drive reports the encoder count of cycle
//                                             C - 1 for cycles C .. C+N-1 (the motor moves on)
//   jump_encoder:joint=J,cycle=C,rad=X        from cycle C on the encoder reads X rad (joint
//                                             side) more than the true angle (a slipped disc)
//   stall:joint=J,cycle=C                     from cycle C the joint is blocked mechanically
//                                             (q̇ = 0 whatever the motor does: stall current)
//   drive_fault:joint=J,cycle=C,code=E        the drive faults at SYNC C with error code E
//                                             (EMCY E, CiA 402 Fault reaction active, Fault)
//   drive_reset:joint=J,cycle=C               the drive restarts at SYNC C (boot-up, NMT
//                                             Pre-operational, object dictionary to defaults)
//
// The same text is the CLI option (`dservo-sim run --inject-fault TEXT`, repeatable) and the
// entries of a scenario's `sim_faults:` list; parse_sim_fault is the one reader of both.
#pragma once

#include <cstdint>
#include <string>

namespace dservo::sim {

enum class SimFaultKind : std::uint8_t {
  kFrozenEncoder,
  kJumpEncoder,
  kStall,
  kDriveFault,
  kDriveReset
};

struct SimFault {
  SimFaultKind kind = SimFaultKind::kStall;
  int joint = 0;                 ///< 1-based; must be a driven joint
  std::uint64_t cycle = 0;       ///< the cycle it starts at (0 = the first SYNC)
  std::uint64_t cycles = 0;      ///< frozen_encoder: how many cycles (>= 1)
  double jump_rad = 0.0;         ///< jump_encoder: joint-side offset, finite, non-zero
  std::uint16_t error_code = 0;  ///< drive_fault: CiA 301 error code, 0x1000..0xFFFF
};

/// Parses one fault in the form above. On failure returns false and sets `error` to a message
/// naming the key and its allowed range (the caller adds the flag or file). Joint numbers are
/// checked for 1..6 here; whether the joint is driven is the caller's check.
bool parse_sim_fault(const std::string& text, SimFault& out, std::string& error);

/// The fault as the text parse_sim_fault reads (for summaries and messages).
std::string describe(const SimFault& f);

}  // namespace dservo::sim
