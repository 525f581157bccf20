// csv.hpp's contract: the header and rows as the tools write them (quoted fields included), and
// every malformed row, unreadable file or missing column a failure naming the file and line.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "csv.hpp"

namespace {

namespace fs = std::filesystem;
using dservo::test::CsvTable;
using dservo::test::read_csv;

std::string write(const std::string& name, const std::string& text) {
  const fs::path d = fs::temp_directory_path() / "dservo-csv-test";
  fs::create_directories(d);
  const std::string p = (d / name).string();
  std::ofstream(p) << text;
  return p;
}

TEST(Csv, HeaderAndRowsWithEmptyAndQuotedFields) {
  const CsvTable t = read_csv(write("good.csv", "a,b,c\n1,,\"x, \"\"y\"\"\"\n,2,\n\"\",3,4\n"));
  EXPECT_EQ(t.header, (std::vector<std::string>{"a", "b", "c"}));
  ASSERT_EQ(t.rows.size(), 3u);
  EXPECT_EQ(t.rows[0], (std::vector<std::string>{"1", "", "x, \"y\""}));
  EXPECT_EQ(t.rows[1], (std::vector<std::string>{"", "2", ""}));  // a trailing empty field counts
  EXPECT_EQ(t.rows[2], (std::vector<std::string>{"", "3", "4"}));
  EXPECT_EQ(t.column("c"), 2u);
  EXPECT_EQ(t.named_rows().at(1).at("b"), "2");
}

TEST(Csv, ARowOfAnotherFieldCountFailsNamingFileAndLineAndIsLeftOut) {
  CsvTable t;
  EXPECT_NONFATAL_FAILURE(t = read_csv(write("short.csv", "a,b\n1,2\n3\n4,5\n")),
                          "short.csv:3: 1 fields, the header has 2");
  EXPECT_EQ(t.rows.size(), 2u);
  EXPECT_NONFATAL_FAILURE(read_csv(write("long.csv", "a,b\n1,2,3\n")),
                          "long.csv:2: 3 fields, the header has 2");
  EXPECT_NONFATAL_FAILURE(read_csv(write("blank.csv", "a,b\n1,2\n\n")), "blank.csv:3: 1 fields");
}

TEST(Csv, AQuotedFieldLeftOpenOrFollowedByTextFails) {
  EXPECT_NONFATAL_FAILURE(read_csv(write("open.csv", "a,b\n1,\"2\n")),
                          "open.csv:2: a bad quoted field");
  EXPECT_NONFATAL_FAILURE(read_csv(write("after.csv", "a,b\n1,\"2\"x\n")),
                          "after.csv:2: a bad quoted field");
}

TEST(Csv, AnUnreadableOrEmptyFileAndAMissingColumnFail) {
  EXPECT_NONFATAL_FAILURE(read_csv("/nonexistent/dservo.csv"),
                          "/nonexistent/dservo.csv: cannot be read");
  EXPECT_NONFATAL_FAILURE(read_csv(write("empty.csv", "")), "empty.csv: empty, no header line");
  const CsvTable t = read_csv(write("one.csv", "a\n1\n"));
  EXPECT_NONFATAL_FAILURE(t.column("b"), "one.csv: no column b");
}

}  // namespace
