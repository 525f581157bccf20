// Child processes of `dservo run`: started in their own process group, told to die with the
// runner (PR_SET_PDEATHSIG), and stopped on every way out (success, error, Ctrl-C, the death
// of another one), so a run leaves no orphans.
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

  // Starts argv[0] with argv; stdout/stderr to the given files ("" = inherit). `role` names
  // the process in messages ("the simulator", "the firmware of joint 2"); "" = the program.
  static Child spawn(const std::vector<std::string>& argv, const std::string& out_file = "",
                     const std::string& err_file = "", const std::string& role = "");
  bool running();
  // Waits up to timeout_s (< 0: forever); returns the exit status, or -1 while still running,
  // 128 + signal when killed by a signal.
  int wait(double timeout_s);
  // SIGTERM, then SIGKILL after grace_s.
  int terminate(double grace_s = 2.0);
  // Sends `sig` to the process and its group (nothing once it has ended).
  void signal(int sig);
  pid_t pid() const { return pid_; }  // -1 once it has ended
  pid_t started_pid() const { return last_pid_; }
  const std::string& name() const { return name_; }
  const std::string& role() const { return role_; }
  const std::string& log_file() const { return log_; }
  int status() const { return status_; }
  // The signal that ended it (0: it exited, or it has not ended).
  int term_signal() const { return signal_; }
  // How it ended, in words: "exited with status 3", "was killed by signal 9 (SIGKILL)".
  std::string how_it_ended() const;

 private:
  pid_t pid_ = -1;
  pid_t last_pid_ = -1;
  int status_ = -1;
  int signal_ = 0;
  std::string name_, role_, log_;
};

// Stops every child still running: SIGTERM to all at once, SIGKILL to those still running
// `grace_s` later; returns when all have ended. Children are signalled in the order given.
void stop_all(const std::vector<Child*>& children, double grace_s);

// The name of a signal: "SIGKILL" (or "signal N" for one without a name).
std::string signal_name(int sig);

// Set by SIGINT/SIGTERM once install_stop_handler() ran.
bool stop_requested();
void install_stop_handler();

// The folder of the running executable (for finding sibling programs).
std::string self_dir();

}  // namespace dservo::tools
