// dservo-fw's command line as a user meets it: --help prints the usage on stdout and exits 0;
// a bad command line prints what is wrong and the usage on stderr and exits 2.
#include <gtest/gtest.h>

#include <string>

#include "run_command.hpp"

namespace {

using dservo::test::SplitCommandResult;

// `dservo-fw ARGS`: its stdout and its stderr apart, with its exit status.
SplitCommandResult fw(const std::string& args) {
  return dservo::test::run_command_split(std::string(DSERVO_FW_EXE) + " " + args);
}

TEST(FirmwareCli, HelpPrintsTheUsageOnStdoutAndExitsZero) {
  for (const char* flag : {"--help", "-h"}) {
    SCOPED_TRACE(flag);
    const SplitCommandResult r = fw(flag);
    EXPECT_EQ(r.status, 0);
    EXPECT_EQ(r.out.rfind("usage: dservo-fw --config JOINT.yaml --bus SPEC", 0), 0u) << r.out;
    EXPECT_NE(r.out.find("--mode realtime|lockstep"), std::string::npos);
    EXPECT_EQ(r.err, "") << "nothing on stderr";
  }
  // Before anything else is checked: no --config or --bus needed, none read.
  EXPECT_EQ(fw("--config /nonexistent.yaml --help").status, 0);
}

TEST(FirmwareCli, ABadCommandLineSaysWhatIsWrongOnStderrAndExitsTwo) {
  struct Case {
    const char* args;
    const char* says;
  };
  for (const Case& c : {Case{"--bogus", "dservo-fw: unknown option --bogus"},
                        Case{"--bus loopback:x", "dservo-fw: --config is required"},
                        Case{"--config a.yaml", "dservo-fw: --bus is required"},
                        Case{"--config a.yaml --bus x --mode fast", "--mode: realtime or lockstep"},
                        Case{"--config a.yaml --bus x --rt-priority 100", "allowed range 1..99"},
                        Case{"--config " DSERVO_FW_EXAMPLES "/joint1.yaml --bus loopback:x --system-bus loopback:y",
                             "--system-bus: " DSERVO_FW_EXAMPLES "/joint1.yaml has no `command` section"}}) {
    SCOPED_TRACE(c.args);
    const SplitCommandResult r = fw(c.args);
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find(c.says), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("usage: dservo-fw"), std::string::npos) << r.err;
    EXPECT_EQ(r.out, "") << "nothing on stdout";
  }
}

}  // namespace
