// What `dservo-sim run` records of a run: the telemetry rows, the candump log with each frame's
// time, and the bus-load accounting of the cycles. The only part of the simulator that writes
// files; it never decides anything about the cycle.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include "dservo/hal/can.h"
#include "dservo/hal/clock.h"
#include "dservo/sim/run_outputs.hpp"

namespace dservo::sim {

struct FileCloser {
  void operator()(std::FILE* f) const {
    if (f != nullptr) std::fclose(f);
  }
};
using File = std::unique_ptr<std::FILE, FileCloser>;
/// Opens `path` for writing (nullptr for ""); RunError "FLAG PATH: cannot write: why".
File open_out(const std::string& path, const char* flag);

/// Frames and worst-case bits on the bus (RunSummary's fields of the same names).
struct BusTraffic {
  std::uint64_t bus_frames = 0;    ///< every frame sent or received, start-up included
  std::uint64_t cycle_frames = 0;  ///< of those, sent or received from the first SYNC on
  std::uint64_t cycle_bits = 0;
  std::uint64_t max_cycle_bits = 0;
  std::uint32_t max_cycle_frames = 0;
};

struct RecorderConfig {
  std::string telemetry_path, candump_path;  ///< "" = not written
  std::string iface;                         ///< the candump interface name
  bool virtual_time = true;  ///< lockstep: candump time = cycle x period; else the wall clock
  std::uint32_t period_us = 1000;
};

class Recorder {
 public:
  /// Opens the files (RunError if one cannot be written) and writes the telemetry header.
  Recorder(const RecorderConfig& config, hal::Clock& clock);

  bool logs_frames() const { return candump_ != nullptr; }
  /// Real time: candump times count from now (the drives' boot-up).
  void start_clock() { origin_ns_ = clock_.now_ns(); }
  /// From now on frames count toward the cycles' bus load.
  void begin_cycles() { in_cycles_ = true; }

  /// A frame the simulator sent in cycle `cycle`.
  void sent(const hal::CanFrame& h, std::uint64_t cycle);
  /// A frame read from the bus in cycle `cycle`; `own`: one of the simulator's, back through
  /// own-frame delivery (logged with the time it was sent, counted when it was sent).
  void received(const hal::CanFrame& h, bool own, std::uint64_t cycle);
  void rows(const TelemetryRow* rows, std::size_t count);
  /// The end of a cycle for the bus-load accounting.
  void close_cycle();
  void flush();
  const BusTraffic& traffic() const { return traffic_; }

 private:
  void count(std::uint8_t len);
  std::uint64_t time_us(std::uint64_t cycle);

  RecorderConfig cfg_;
  hal::Clock& clock_;
  File telemetry_, candump_;
  hal::TimeNs origin_ns_ = 0;
  bool in_cycles_ = false;
  // The send times of the simulator's own frames, until their copies come back (a ring: the
  // bus returns own frames long before 256 more are sent).
  std::array<std::uint64_t, 256> sent_time_us_{};
  std::uint64_t sent_head_ = 0, sent_tail_ = 0;
  std::uint32_t cycle_frames_now_ = 0;
  std::uint64_t cycle_bits_now_ = 0;
  BusTraffic traffic_{};
};

}  // namespace dservo::sim
