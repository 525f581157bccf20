// A frame the simulator puts on the bus at a cycle of the run, as another node would send it
// (a master's broadcast NMT command, a configuration tool's SDO write): for testing what the
// controllers and the drives do when such a frame comes mid-move.
//
//   CYCLE:ID#DATA      e.g. 800:000#8100 (NMT reset node, every node), 800:602#2312200000000000
//
// ID is the standard identifier in hex (cansend's notation), DATA 0..8 bytes as hex pairs. The
// frame goes out in cycle CYCLE right after the cycle's SYNC burst (and the frames held back
// from the cycle before), and the simulator's own drives receive it there too, as every node
// on the bus does. An identifier the simulator sends itself (SYNC, its drives' EMCY, TPDOs, SDO
// answers, heartbeats) is refused: the controllers would take it for the drive's own.
//
// The same text is the CLI option (`dservo-sim run --inject-frame TEXT`, repeatable) and what a
// scenario's `inject_frames:` entries become; parse_injected_frame is the one reader.
#pragma once

#include <cstdint>
#include <string>

#include "dservo/protocol/frame.hpp"

namespace dservo::sim {

struct InjectedFrame {
  std::uint64_t cycle = 0;  ///< the SYNC cycle it goes out in (0 = the first SYNC)
  protocol::Frame frame;
};

/// Parses one frame in the form above. On failure returns false and sets `error` to a message
/// naming the part and its allowed range (the caller adds the flag or file). Whether the
/// identifier is one of the simulator's own is the caller's check (it knows the drives).
bool parse_injected_frame(const std::string& text, InjectedFrame& out, std::string& error);

/// The frame as the text parse_injected_frame reads (for summaries and messages).
std::string describe(const InjectedFrame& f);

}  // namespace dservo::sim
