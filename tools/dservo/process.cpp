#include "process.hpp"

#include <fcntl.h>
#include <signal.h>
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

Child::Child(Child&& o) noexcept : pid_(o.pid_), status_(o.status_), name_(std::move(o.name_)) { o.pid_ = -1; }
Child& Child::operator=(Child&& o) noexcept {
  if (this != &o) {
    if (pid_ > 0) terminate();
    pid_ = o.pid_;
    status_ = o.status_;
    name_ = std::move(o.name_);
    o.pid_ = -1;
  }
  return *this;
}
Child::~Child() {
  if (pid_ > 0) terminate(1.0);
}

Child Child::spawn(const std::vector<std::string>& argv, const std::string& out_file,
                   const std::string& err_file) {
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
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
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
  c.name_ = std::filesystem::path(argv[0]).filename().string();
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
      status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      pid_ = -1;
      return status_;
    }
    if (r < 0 && errno != EINTR) {
      pid_ = -1;
      return status_;
    }
    if (std::chrono::steady_clock::now() >= until) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

int Child::terminate(double grace_s) {
  if (pid_ <= 0) return status_;
  kill(-pid_, SIGTERM);
  kill(pid_, SIGTERM);
  if (wait(grace_s) == -1) {
    kill(-pid_, SIGKILL);
    kill(pid_, SIGKILL);
    wait(-1);
  }
  return status_;
}

}  // namespace dservo::tools
