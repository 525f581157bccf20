// Test support: read a CSV file the tools wrote (telemetry, plant, firmware, sweep tables).
//
// Contract: the first line is the header (the column names); every further line is one row
// with exactly as many fields as the header. Fields are split at commas; a field in double
// quotes may hold commas and doubled quotes ("" for "), as the tools quote a text field that
// needs it. A row of another field count, or with a bad quoted field, fails the calling test
// with the file, the line number and what is wrong, and is not among the rows; so does a file
// that cannot be read or has no header. A missing row therefore never passes unnoticed.
#pragma once

#include <gtest/gtest.h>

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace dservo::test {

// The fields of one CSV line into `fields`; false if a quoted field is not closed, or its
// closing quote is followed by anything but a comma.
inline bool split_csv_line(const std::string& line, std::vector<std::string>& fields) {
  fields.assign(1, std::string());
  std::size_t i = 0;
  while (i < line.size()) {
    std::string& field = fields.back();
    if (line[i] == '"' && field.empty()) {
      ++i;
      for (;;) {
        if (i >= line.size()) return false;  // the quote is still open at the line's end
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            field += '"';
            i += 2;
            continue;
          }
          ++i;
          break;
        }
        field += line[i++];
      }
      if (i < line.size() && line[i] != ',') return false;
    }
    if (i >= line.size()) break;
    if (line[i] == ',') {
      fields.emplace_back();
    } else {
      fields.back() += line[i];
    }
    ++i;
  }
  return true;
}

struct CsvTable {
  std::string path;                            // the file read, for messages
  std::vector<std::string> header;             // the column names
  std::vector<std::vector<std::string>> rows;  // each with header.size() fields

  // The index of column `name`; if there is none, a failure naming the file and the column
  // (and 0, so that the test goes on to report what else it finds).
  std::size_t column(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name) return i;
    }
    ADD_FAILURE() << path << ": no column " << name;
    return 0;
  }

  // The rows with each field under its column's name.
  std::vector<std::map<std::string, std::string>> named_rows() const {
    std::vector<std::map<std::string, std::string>> out;
    for (const auto& row : rows) {
      std::map<std::string, std::string> named;
      for (std::size_t i = 0; i < header.size(); ++i) named[header[i]] = row[i];
      out.push_back(named);
    }
    return out;
  }
};

inline CsvTable read_csv(const std::filesystem::path& p) {
  CsvTable t;
  t.path = p.string();
  std::ifstream in(p);
  if (!in) {
    ADD_FAILURE() << t.path << ": cannot be read";
    return t;
  }
  std::string line;
  if (!std::getline(in, line)) {
    ADD_FAILURE() << t.path << ": empty, no header line";
    return t;
  }
  if (!split_csv_line(line, t.header))
    ADD_FAILURE() << t.path << ":1: a bad quoted field in the header";
  std::vector<std::string> fields;
  for (long line_no = 2; std::getline(in, line); ++line_no) {
    if (!split_csv_line(line, fields)) {
      ADD_FAILURE() << t.path << ":" << line_no
                    << ": a bad quoted field (not closed, or more than a comma after it): " << line;
    } else if (fields.size() != t.header.size()) {
      ADD_FAILURE() << t.path << ":" << line_no << ": " << fields.size()
                    << " fields, the header has " << t.header.size() << ": " << line;
    } else {
      t.rows.push_back(fields);
    }
  }
  return t;
}

}  // namespace dservo::test
