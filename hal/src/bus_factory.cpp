#include "dservo/hal/bus_factory.h"

#include <cstdlib>

#include "dservo/hal/inproc_bus.h"
#include "dservo/hal/loopback.h"
#include "dservo/hal/socketcan.h"

namespace dservo::hal {

namespace {

bool parse_flag(const std::string& key, const std::string& value, bool& out, std::string& error) {
  if (value == "1" || value == "true" || value == "on" || value.empty()) {
    out = true;
  } else if (value == "0" || value == "false" || value == "off") {
    out = false;
  } else {
    error = "option " + key + "=" + value + ": expected 0 or 1";
    return false;
  }
  return true;
}

bool parse_count(const std::string& key, const std::string& value, long lo, long hi, long& out,
                 std::string& error) {
  char* end = nullptr;
  const long v = std::strtol(value.c_str(), &end, 10);
  if (value.empty() || *end != '\0' || v < lo || v > hi) {
    error = "option " + key + "=" + value + ": expected a number in " + std::to_string(lo) + ".." +
            std::to_string(hi);
    return false;
  }
  out = v;
  return true;
}

}  // namespace

bool parse_bus_spec(std::string_view spec_view, BusSpec& out, std::string& error) {
  const std::string spec(spec_view);
  out = BusSpec{};
  const std::size_t colon = spec.find(':');
  if (colon == std::string::npos) {
    error = "bus spec '" + spec +
            "': expected socketcan:IFNAME, loopback:NAME or inproc:NAME (e.g. socketcan:vcan0)";
    return false;
  }
  out.backend = spec.substr(0, colon);
  const std::size_t q = spec.find('?', colon + 1);
  out.name = spec.substr(colon + 1, q == std::string::npos ? std::string::npos : q - colon - 1);
  if (out.backend != "socketcan" && out.backend != "loopback" && out.backend != "inproc") {
    error = "bus spec '" + spec + "': unknown backend '" + out.backend +
            "' (socketcan, loopback or inproc)";
    return false;
  }
  if (out.name.empty()) {
    error = "bus spec '" + spec + "': missing name after '" + out.backend + ":'";
    return false;
  }
  if (q == std::string::npos) return true;
  std::size_t pos = q + 1;
  while (pos <= spec.size()) {
    std::size_t amp = spec.find('&', pos);
    if (amp == std::string::npos) amp = spec.size();
    const std::string item = spec.substr(pos, amp - pos);
    pos = amp + 1;
    if (item.empty()) continue;
    const std::size_t eq = item.find('=');
    const std::string key = item.substr(0, eq);
    const std::string value = eq == std::string::npos ? "" : item.substr(eq + 1);
    bool ok = true;
    long n = 0;
    if (key == "own") {
      ok = parse_flag(key, value, out.options.receive_own, error);
    } else if (key == "fd") {
      ok = parse_flag(key, value, out.options.fd, error);
    } else if (key == "err") {
      ok = parse_flag(key, value, out.options.error_frames, error);
    } else if (key == "rxq") {
      ok = parse_count(key, value, 1, 1 << 20, n, error);
      out.options.rx_queue_frames = static_cast<std::size_t>(n);
    } else if (key == "wait_ms" && out.backend == "loopback") {
      ok = parse_count(key, value, 0, 600000, n, error);
      out.wait_ms = static_cast<int>(n);
    } else {
      error = "bus spec '" + spec + "': unknown option '" + key + "' (own, fd, err, rxq" +
              (out.backend == "loopback" ? ", wait_ms)" : ")");
      return false;
    }
    if (!ok) {
      error = "bus spec '" + spec + "': " + error;
      return false;
    }
  }
  return true;
}

OpenResult open_bus(std::string_view spec) {
  BusSpec s;
  std::string error;
  if (!parse_bus_spec(spec, s, error)) {
    OpenResult r;
    r.status = Status::invalid_argument;
    r.error = error;
    return r;
  }
  if (s.backend == "socketcan") return open_socketcan(s.name, s.options);
  if (s.backend == "loopback") return open_loopback(s.name, s.options, s.wait_ms);
  return open_inproc(s.name, s.options);
}

}  // namespace dservo::hal
