// dservo-fw's command line (firmware/app/README.md, "Command line").
#pragma once

#include <string>

namespace dservo::app {

struct Options {
  std::string config, bus, telemetry, summary;
  std::string system_bus;  // a second bus for a commanded joint's supervisor ("": the drive bus)
  bool lockstep = false;
  int rt_priority = 0;
  std::string cpus;
  bool lock_memory = false;
  bool require_rt = false;
  long max_cycles = -1;
};

struct ParseResult {
  enum class Kind { kRun, kHelp, kError } kind = Kind::kRun;
  std::string error;  // kError: what is wrong, naming the option
};

ParseResult parse_args(int argc, char** argv, Options& out);

// The usage text (ends with a newline).
const char* usage_text();

}  // namespace dservo::app
