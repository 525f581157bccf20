// run_command.hpp's contract: the exit status (-1 for a command killed by a signal), stdout and
// stderr together in run_command, apart in run_command_split, which drains both as they come.
#include <gtest/gtest.h>

#include <string>

#include "run_command.hpp"

namespace {

using dservo::test::run_command;
using dservo::test::run_command_split;

TEST(RunCommand, TakesBothStreamsTogetherAndTheExitStatus) {
  const auto r = run_command("echo out; echo err >&2; exit 3");
  EXPECT_EQ(r.status, 3);
  EXPECT_EQ(r.out, "out\nerr\n");
}

TEST(RunCommand, SplitKeepsStdoutApartFromStderr) {
  const auto r = run_command_split("echo out; echo err >&2; echo more; exit 4");
  EXPECT_EQ(r.status, 4);
  EXPECT_EQ(r.out, "out\nmore\n");
  EXPECT_EQ(r.err, "err\n");
  const auto quiet = run_command_split("true");
  EXPECT_EQ(quiet.status, 0);
  EXPECT_EQ(quiet.out, "");
  EXPECT_EQ(quiet.err, "");
}

// More than a pipe holds (64 KiB) on stderr before anything on stdout: a reader that waited for
// stdout's end first would never see it.
TEST(RunCommand, SplitReadsBothStreamsAsTheyCome) {
  const auto r = run_command_split(
      "head -c 300000 /dev/zero | tr '\\0' e >&2; head -c 200000 /dev/zero | tr '\\0' o");
  EXPECT_EQ(r.status, 0);
  EXPECT_EQ(r.out, std::string(200000, 'o'));
  EXPECT_EQ(r.err, std::string(300000, 'e'));
}

TEST(RunCommand, ACommandKilledByASignalIsStatusMinusOne) {
  EXPECT_EQ(run_command("kill -KILL $$").status, -1);
  EXPECT_EQ(run_command_split("echo before; kill -KILL $$").status, -1);
}

}  // namespace
