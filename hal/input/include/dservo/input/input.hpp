// What every reader of a user's file does the same way: the configuration of dservo-fw, the
// scenarios of `dservo`, the model files of the simulator, the feedforward tables.
//
//   read_text_file   the whole file, or an error naming it: no such file, is a directory,
//                    unreadable (with the system's reason); never an exception
//   excerpt          untrusted text quoted in a message: at most 40 characters, every
//                    byte outside printable ASCII written as \xNN, so that a binary file cannot
//                    flood or confuse a terminal
//   key_problem      a YAML tree's first duplicate key (yaml-cpp keeps both and a lookup sees
//                    only one of them: a silent error) or non-scalar key, with its line
//
// Host and Linux-board configuration code (allocates, may use the standard library freely).
#pragma once

#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>
#include <sys/stat.h>

namespace dservo::input {

struct TextFile {
  bool ok = false;
  std::string text;
  std::string error;  // "PATH: ..." when !ok
};

// `what` names the kind of file for the message ("scenario file", "model file", ...).
inline TextFile read_text_file(const std::string& path, const char* what) {
  TextFile r;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int e = errno;
    r.error = path + ": cannot open the " + what + ": " +
              (e == ENOENT ? std::string("no such file") : std::string(std::strerror(e)));
    return r;
  }
  if (S_ISDIR(st.st_mode)) {
    r.error = path + ": is a directory, not a " + what;
    return r;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    r.error = path + ": cannot open the " + what + ": " + std::strerror(errno);
    return r;
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) {
    r.error = path + ": cannot read the " + what;
    return r;
  }
  r.text = ss.str();
  r.ok = true;
  return r;
}

// At most max_chars characters of output (escapes count), then "..." if anything was cut.
inline std::string excerpt(std::string_view s, std::size_t max_chars = 40) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    char piece[8] = {static_cast<char>(c), 0};
    if (!(c >= 0x20 && c < 0x7F && c != '\\')) std::snprintf(piece, sizeof piece, "\\x%02X", c);
    if (out.size() + std::strlen(piece) > max_chars) {
      out += "...";
      break;
    }
    out += piece;
  }
  return out;
}

struct KeyProblem {
  bool found = false;
  int line = 0;       // 1-based line of the offending key
  std::string field;  // dotted path of the key ("motor.k_r", "joints[1].drive")
  std::string what;   // "duplicate key (first given on line N)" or "key must be a plain name"
};

namespace detail {
inline void scan_keys(const YAML::Node& n, const std::string& path, KeyProblem& p) {
  if (p.found) return;
  if (n.IsMap()) {
    std::set<std::string> seen_keys;
    std::vector<std::pair<std::string, int>> first_line;
    for (auto it = n.begin(); it != n.end() && !p.found; ++it) {
      // Copies: it-> yields a temporary pair, a reference to its members would dangle.
      const YAML::Node k = it->first;
      const YAML::Node v = it->second;
      const int line = k.Mark().line >= 0 ? k.Mark().line + 1 : 1;
      if (!k.IsScalar()) {
        p = {true, line, path.empty() ? std::string("(key)") : path,
             "a key must be a plain name, not a list or a mapping"};
        return;
      }
      const std::string key = k.Scalar();
      // The path quotes the key printably (a key may hold any byte, NUL included).
      const std::string field = path.empty() ? excerpt(key) : path + "." + excerpt(key);
      if (!seen_keys.insert(key).second) {
        int first = 0;
        for (const auto& f : first_line) {
          if (f.first == key) first = f.second;
        }
        p = {true, line, field,
             "duplicate key (first given on line " + std::to_string(first) + ")"};
        return;
      }
      first_line.emplace_back(key, line);
      scan_keys(v, field, p);
    }
  } else if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size() && !p.found; ++i) {
      scan_keys(n[i], path + "[" + std::to_string(i) + "]", p);
    }
  }
}
}  // namespace detail

inline KeyProblem key_problem(const YAML::Node& root) {
  KeyProblem p;
  detail::scan_keys(root, "", p);
  return p;
}

}  // namespace dservo::input
