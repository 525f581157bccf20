#include "dservo/app/telemetry_writer.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>

namespace dservo::app {

bool TelemetryWriter::open(const std::string& path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd_ < 0) return false;
  static const char kHeader[] =
      "cycle,t_s,q_d_rad,q_rad,e_rad,v_c_V,node,phase,drive_state,controlword,fresh,fault,"
      "reaction\n";
  append(kHeader, sizeof kHeader - 1);
  return true;
}

void TelemetryWriter::row(const joint::Telemetry& t) {
  if (fd_ < 0) return;
  char line[320];
  const int n =
      std::snprintf(line, sizeof line, "%u,%.17g,%.17g,%.17g,%.17g,%.17g,%s,%s,%u,%u,%d,%s,%s\n",
                    t.cycle, t.t_s, t.q_d_rad, t.q_rad, t.e_rad, t.v_c_V, joint::to_string(t.node),
                    joint::to_string(t.phase), static_cast<unsigned>(t.drive_state), t.controlword,
                    t.feedback_fresh ? 1 : 0, joint::to_string(t.fault),
                    joint::to_string(t.reaction));
  if (n > 0) {
    const auto len = static_cast<std::size_t>(n);
    append(line, len < sizeof line ? len : sizeof line - 1);
  }
}

void TelemetryWriter::close() {
  flush();
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void TelemetryWriter::append(const char* s, std::size_t n) {
  if (used_ + n > sizeof buf_) flush();
  std::memcpy(buf_ + used_, s, n);
  used_ += n;
}

void TelemetryWriter::flush() {
  std::size_t off = 0;
  while (fd_ >= 0 && off < used_) {
    const ssize_t w = ::write(fd_, buf_ + off, used_ - off);
    if (w <= 0) break;
    off += static_cast<std::size_t>(w);
  }
  used_ = 0;
}

}  // namespace dservo::app
