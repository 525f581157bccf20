#include "dservo/app/telemetry_writer.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <charconv>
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

namespace {

// The row's fields one after the other, each followed by `sep`. Doubles as printf's "%.17g"
// (std::to_chars general with precision 17 is specified to give exactly those characters;
// glibc's printf takes several times longer for them, and the row is written every cycle).
class Row {
 public:
  Row(char* buf, std::size_t size) : p_(buf), end_(buf + size) {}
  void num(double v, char sep) { put(std::to_chars(p_, end_, v, std::chars_format::general, 17), sep); }
  void num(unsigned long v, char sep) { put(std::to_chars(p_, end_, v), sep); }
  void num(int v, char sep) { put(std::to_chars(p_, end_, v), sep); }
  void text(const char* s, char sep) {
    const std::size_t n = std::strlen(s);
    if (ok_ && static_cast<std::size_t>(end_ - p_) > n) {
      std::memcpy(p_, s, n);
      p_ += n;
      *p_++ = sep;
    } else {
      ok_ = false;
    }
  }
  // The length written, 0 if it did not fit.
  std::size_t length(const char* buf) const { return ok_ ? static_cast<std::size_t>(p_ - buf) : 0; }

 private:
  void put(std::to_chars_result r, char sep) {
    if (ok_ && r.ec == std::errc() && r.ptr < end_) {
      p_ = r.ptr;
      *p_++ = sep;
    } else {
      ok_ = false;
    }
  }
  char* p_;
  char* end_;
  bool ok_ = true;
};

}  // namespace

void TelemetryWriter::row(const joint::Telemetry& t) {
  if (fd_ < 0) return;
  char line[320];
  Row r(line, sizeof line);
  r.num(static_cast<unsigned long>(t.cycle), ',');
  r.num(t.t_s, ',');
  r.num(t.q_d_rad, ',');
  r.num(t.q_rad, ',');
  r.num(t.e_rad, ',');
  r.num(t.v_c_V, ',');
  r.text(joint::to_string(t.node), ',');
  r.text(joint::to_string(t.phase), ',');
  r.num(static_cast<unsigned long>(t.drive_state), ',');
  r.num(static_cast<unsigned long>(t.controlword), ',');
  r.num(t.feedback_fresh ? 1 : 0, ',');
  r.text(joint::to_string(t.fault), ',');
  r.text(joint::to_string(t.reaction), '\n');
  append(line, r.length(line));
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
