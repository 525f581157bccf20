#include "process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

namespace dservo::tools {
namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }
}  // namespace

bool stop_requested() { return g_stop != 0; }

void install_stop_handler() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

std::string self_dir() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

std::string signal_name(int sig) {
  const char* abbrev = sigabbrev_np(sig);
  return abbrev != nullptr ? std::string("SIG") + abbrev : fmt::format("signal {}", sig);
}

Child::Child(Child&& o) noexcept
    : pid_(o.pid_), last_pid_(o.last_pid_), status_(o.status_), signal_(o.signal_),
      name_(std::move(o.name_)), role_(std::move(o.role_)), log_(std::move(o.log_)) {
  o.pid_ = -1;
}
Child& Child::operator=(Child&& o) noexcept {
  if (this != &o) {
    if (pid_ > 0) terminate();
    pid_ = o.pid_;
    last_pid_ = o.last_pid_;
    status_ = o.status_;
    signal_ = o.signal_;
    name_ = std::move(o.name_);
    role_ = std::move(o.role_);
    log_ = std::move(o.log_);
    o.pid_ = -1;
  }
  return *this;
}
Child::~Child() {
  if (pid_ > 0) terminate(1.0);
}

Child Child::spawn(const std::vector<std::string>& argv, const std::string& out_file,
                   const std::string& err_file, const std::string& role) {
  if (argv.empty()) throw std::runtime_error("spawn: no program");
  if (access(argv[0].c_str(), X_OK) != 0) {
    throw std::runtime_error("cannot run " + argv[0] + ": " + std::strerror(errno));
  }
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    // Child: die with the runner, keep Ctrl-C to the runner (its own process group).
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(127);
    setpgid(0, 0);
    ::signal(SIGINT, SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    auto redirect = [](const std::string& f, int fd) {
      if (f.empty()) return;
      const int o = open(f.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
      if (o >= 0) dup2(o, fd);
    };
    redirect(out_file, STDOUT_FILENO);
    redirect(err_file, STDERR_FILENO);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  setpgid(pid, pid);
  Child c;
  c.pid_ = pid;
  c.last_pid_ = pid;
  c.name_ = std::filesystem::path(argv[0]).filename().string();
  c.role_ = role.empty() ? c.name_ : role;
  c.log_ = err_file.empty() ? out_file : err_file;
  return c;
}

bool Child::running() { return pid_ > 0 && wait(0.0) == -1; }

int Child::wait(double timeout_s) {
  if (pid_ <= 0) return status_;
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s < 0 ? 1e9 : timeout_s);
  for (;;) {
    int st = 0;
    const pid_t r = waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      signal_ = WIFSIGNALED(st) ? WTERMSIG(st) : 0;
      status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      pid_ = -1;
      return status_;
    }
    if (r < 0 && errno != EINTR) {
      pid_ = -1;
      return status_;
    }
    if (std::chrono::steady_clock::now() >= until) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

void Child::signal(int sig) {
  if (pid_ <= 0) return;
  kill(-pid_, sig);
  kill(pid_, sig);
}

int Child::terminate(double grace_s) {
  if (pid_ <= 0) return status_;
  signal(SIGTERM);
  if (wait(grace_s) == -1) {
    signal(SIGKILL);
    wait(-1);
  }
  return status_;
}

std::string Child::how_it_ended() const {
  if (pid_ > 0 || status_ < 0) return "is still running";
  if (signal_ != 0) return fmt::format("was killed by signal {} ({})", signal_, signal_name(signal_));
  return fmt::format("exited with status {}", status_);
}

void stop_all(const std::vector<Child*>& children, double grace_s) {
  for (Child* c : children) c->signal(SIGTERM);
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(grace_s);
  for (Child* c : children) {
    const double left = std::chrono::duration<double>(until - std::chrono::steady_clock::now()).count();
    if (c->wait(left > 0 ? left : 0.0) == -1) {
      c->signal(SIGKILL);
      c->wait(-1);
    }
  }
}

}  // namespace dservo::tools
