// dservo-fw's command line as a user meets it: --help prints the usage on stdout and exits 0;
// a bad command line prints what is wrong and the usage on stderr and exits 2.
#include <gtest/gtest.h>

#include <string>

#include "run_command.hpp"

namespace {

using dservo::test::CommandResult;

// stdout only / stderr only of `dservo-fw ARGS`, with its exit status.
CommandResult out_of(const std::string& args) {
  return dservo::test::run_command("(" + std::string(DSERVO_FW_EXE) + " " + args + " 2>/dev/null)");
}
CommandResult err_of(const std::string& args) {
  return dservo::test::run_command("(" + std::string(DSERVO_FW_EXE) + " " + args + " >/dev/null)");
}

TEST(FirmwareCli, HelpPrintsTheUsageOnStdoutAndExitsZero) {
  for (const char* flag : {"--help", "-h"}) {
    SCOPED_TRACE(flag);
    const CommandResult out = out_of(flag);
    EXPECT_EQ(out.status, 0);
    EXPECT_EQ(out.out.rfind("usage: dservo-fw --config JOINT.yaml --bus SPEC", 0), 0u) << out.out;
    EXPECT_NE(out.out.find("--mode realtime|lockstep"), std::string::npos);
    const CommandResult err = err_of(flag);
    EXPECT_EQ(err.status, 0);
    EXPECT_EQ(err.out, "") << "nothing on stderr";
  }
  // Before anything else is checked: no --config or --bus needed, none read.
  EXPECT_EQ(out_of("--config /nonexistent.yaml --help").status, 0);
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
                        Case{"--config a.yaml --bus x --rt-priority 100", "allowed range 1..99"}}) {
    SCOPED_TRACE(c.args);
    const CommandResult err = err_of(c.args);
    EXPECT_EQ(err.status, 2);
    EXPECT_NE(err.out.find(c.says), std::string::npos) << err.out;
    EXPECT_NE(err.out.find("usage: dservo-fw"), std::string::npos) << err.out;
    EXPECT_EQ(out_of(c.args).out, "") << "nothing on stdout";
  }
}

}  // namespace
