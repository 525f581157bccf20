#include "cli.hpp"

#include <cstdlib>

namespace dservo::app {

const char* usage_text() {
  return "usage: dservo-fw --config JOINT.yaml --bus SPEC [--system-bus SPEC] "
         "[--mode realtime|lockstep] [--telemetry FILE.csv] [--summary FILE.json]\n"
         "                 [--rt-priority N] [--cpu LIST] [--lock-memory] [--require-rt] "
         "[--cycles N]\n  SPEC: socketcan:vcan0 | loopback:NAME | inproc:NAME\n";
}

ParseResult parse_args(int argc, char** argv, Options& o) {
  const auto error = [](std::string why) {
    return ParseResult{ParseResult::Kind::kError, std::move(why)};
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&](std::string& dst) {
      if (i + 1 >= argc) return false;
      dst = argv[++i];
      return true;
    };
    std::string v;
    if (a == "--help" || a == "-h") {
      return ParseResult{ParseResult::Kind::kHelp, {}};
    } else if (a == "--config") {
      if (!val(o.config)) return error("--config needs a file");
    } else if (a == "--bus") {
      if (!val(o.bus)) return error("--bus needs a spec");
    } else if (a == "--system-bus") {
      if (!val(o.system_bus)) return error("--system-bus needs a spec");
    } else if (a == "--telemetry") {
      if (!val(o.telemetry)) return error("--telemetry needs a file");
    } else if (a == "--summary") {
      if (!val(o.summary)) return error("--summary needs a file");
    } else if (a == "--mode") {
      if (!val(v) || (v != "realtime" && v != "lockstep")) {
        return error("--mode: realtime or lockstep");
      }
      o.lockstep = v == "lockstep";
    } else if (a == "--rt-priority") {
      if (!val(v)) return error("--rt-priority needs 1..99");
      char* end = nullptr;
      const long p = std::strtol(v.c_str(), &end, 10);
      if (*end || p < 1 || p > 99) return error("--rt-priority: allowed range 1..99");
      o.rt_priority = static_cast<int>(p);
    } else if (a == "--cpu") {
      if (!val(o.cpus)) return error("--cpu needs a list, e.g. 1 or 0,2-3");
    } else if (a == "--lock-memory") {
      o.lock_memory = true;
    } else if (a == "--require-rt") {
      o.require_rt = true;
    } else if (a == "--cycles") {
      if (!val(v)) return error("--cycles needs a count");
      o.max_cycles = std::strtol(v.c_str(), nullptr, 10);
    } else {
      return error("unknown option " + a);
    }
  }
  if (o.config.empty()) return error("--config is required");
  if (o.bus.empty()) return error("--bus is required");
  return {};
}

}  // namespace dservo::app
