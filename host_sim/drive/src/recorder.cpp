#include "recorder.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cstring>

#include "dservo/protocol/bus_load.hpp"
#include "dservo/sim/bus_run.hpp"

namespace dservo::sim {

File open_out(const std::string& path, const char* flag) {
  if (path.empty()) return nullptr;
  File f(std::fopen(path.c_str(), "w"));
  if (!f) {
    throw RunError(fmt::format("{} {}: cannot write: {}", flag, path, std::strerror(errno)));
  }
  std::setvbuf(f.get(), nullptr, _IOFBF, 1 << 16);
  return f;
}

Recorder::Recorder(const RecorderConfig& c, hal::Clock& clock)
    : cfg_(c),
      clock_(clock),
      telemetry_(open_out(c.telemetry_path, "--telemetry")),
      candump_(open_out(c.candump_path, "--candump")) {
  if (telemetry_) std::fputs(kTelemetryHeader, telemetry_.get());
}

void Recorder::count(std::uint8_t len) {
  ++traffic_.bus_frames;
  if (in_cycles_) {
    ++cycle_frames_now_;
    cycle_bits_now_ += protocol::bus::classic_frame_bits(len);
  }
}

void Recorder::close_cycle() {
  traffic_.cycle_frames += cycle_frames_now_;
  traffic_.cycle_bits += cycle_bits_now_;
  if (cycle_bits_now_ > traffic_.max_cycle_bits) traffic_.max_cycle_bits = cycle_bits_now_;
  if (cycle_frames_now_ > traffic_.max_cycle_frames) traffic_.max_cycle_frames = cycle_frames_now_;
  cycle_frames_now_ = 0;
  cycle_bits_now_ = 0;
}

std::uint64_t Recorder::time_us(std::uint64_t cycle) {
  if (cfg_.virtual_time) return cycle * cfg_.period_us;  // virtual: cycle x period
  // Real time: when the simulator took the frame, from the drives' boot-up on.
  const std::int64_t d = hal::elapsed_ns(clock_.now_ns(), origin_ns_);
  return d > 0 ? static_cast<std::uint64_t>(d) / 1000u : 0u;
}

void Recorder::sent(const hal::CanFrame& h, std::uint64_t cycle) {
  count(h.len);
  // With own-frame delivery the copy comes back and is logged in bus order then, with the
  // time noted here.
  if (candump_) sent_time_us_[sent_head_++ % sent_time_us_.size()] = time_us(cycle);
}

// The candump time of a frame: for the simulator's own frames (returned by own-frame delivery
// in the order they were sent) the time they were sent, so that an answer sent in cycle k
// carries cycle k even if its copy is read in cycle k + 1.
void Recorder::received(const hal::CanFrame& h, bool own, std::uint64_t cycle) {
  if (candump_) {
    std::uint64_t t_us = time_us(cycle);
    if (own && sent_head_ != sent_tail_) t_us = sent_time_us_[sent_tail_++ % sent_time_us_.size()];
    char line[256];
    const std::size_t n =
        format_candump_line(t_us, cfg_.iface.c_str(), h.id, (h.flags & hal::kCanFlagIde) != 0,
                            h.data.data(), h.len, line, sizeof line);
    if (n > 0) std::fwrite(line, 1, n, candump_.get());
  }
  if (!own) count(h.len);
}

void Recorder::rows(const TelemetryRow* rows, std::size_t count) {
  if (!telemetry_) return;
  char buf[512];
  for (std::size_t k = 0; k < count; ++k) {
    const std::size_t n = format_telemetry_row(rows[k], buf, sizeof buf);
    std::fwrite(buf, 1, n, telemetry_.get());
  }
}

void Recorder::flush() {
  if (telemetry_) std::fflush(telemetry_.get());
  if (candump_) std::fflush(candump_.get());
}

}  // namespace dservo::sim
