// Child processes of `dservo run`: started in their own process group, told to die with the
// runner (PR_SET_PDEATHSIG), and stopped on every way out (success, error, Ctrl-C), so a run
// leaves no orphans.
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

namespace dservo::tools {

class Child {
 public:
  Child() = default;
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;
  Child(Child&& o) noexcept;
  Child& operator=(Child&& o) noexcept;
  ~Child();  // terminate() if still running

  // Starts argv[0] with argv; stdout/stderr to the given files ("" = inherit).
  static Child spawn(const std::vector<std::string>& argv, const std::string& out_file = "",
                     const std::string& err_file = "");
  bool running();
  // Waits up to timeout_s (< 0: forever); returns the exit status, or -1 while still running,
  // 128 + signal when killed by a signal.
  int wait(double timeout_s);
  // SIGTERM, then SIGKILL after grace_s.
  int terminate(double grace_s = 2.0);
  pid_t pid() const { return pid_; }
  const std::string& name() const { return name_; }
  int status() const { return status_; }

 private:
  pid_t pid_ = -1;
  int status_ = -1;
  std::string name_;
};

// Set by SIGINT/SIGTERM once install_stop_handler() ran.
bool stop_requested();
void install_stop_handler();

// The folder of the running executable (for finding sibling programs).
std::string self_dir();

}  // namespace dservo::tools
