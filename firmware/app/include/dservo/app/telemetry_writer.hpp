// dservo-fw's telemetry file: one CSV row per cycle
// (cycle,t_s,q_d_rad,q_rad,e_rad,v_c_V,node,phase,drive_state,controlword,fresh,fault,reaction).
// Rows are formatted into a fixed buffer and written with write(2): no allocation on the loop
// path; %.17g keeps every double exactly, so lockstep runs compare byte for byte.
#pragma once

#include <cstddef>
#include <string>

#include "dservo/joint/joint.hpp"

namespace dservo::app {

class TelemetryWriter {
 public:
  TelemetryWriter() = default;
  TelemetryWriter(const TelemetryWriter&) = delete;
  TelemetryWriter& operator=(const TelemetryWriter&) = delete;
  ~TelemetryWriter() { close(); }

  // Creates the file and writes the header; false if it cannot be written.
  bool open(const std::string& path);
  bool is_open() const { return fd_ >= 0; }
  void row(const joint::Telemetry& t);
  void close();

 private:
  void append(const char* s, std::size_t n);
  void flush();

  int fd_ = -1;
  std::size_t used_ = 0;
  char buf_[1 << 16];
};

}  // namespace dservo::app
