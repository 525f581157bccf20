// Test support: run a command line through the shell (/bin/sh -c) and return its exit status
// (-1 if it did not exit normally) with what it wrote: run_command takes stdout and stderr
// together, in the order written; run_command_split keeps them apart, for a test that checks
// which stream a message went to or parses stdout alone.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <string>

namespace dservo::test {

struct CommandResult {
  int status = -1;
  std::string out;
};

inline CommandResult run_command(const std::string& command_line) {
  CommandResult r;
  // The whole command line grouped, so that stderr of every command in it is taken, not only
  // the last one's (`a; b 2>&1` would leave a's on the test's own stderr).
  FILE* p = popen(("{ " + command_line + "\n} 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n = 0;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

struct SplitCommandResult {
  int status = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Both streams are read as they come (poll), so a command that fills one pipe while the test
// would be reading the other cannot block. If the pipes or the fork cannot be had: status -1,
// nothing read.
inline SplitCommandResult run_command_split(const std::string& command_line) {
  SplitCommandResult r;
  int out_pipe[2] = {-1, -1};
  int err_pipe[2] = {-1, -1};
  if (pipe2(out_pipe, O_CLOEXEC) != 0) return r;
  if (pipe2(err_pipe, O_CLOEXEC) != 0) {
    close(out_pipe[0]);
    close(out_pipe[1]);
    return r;
  }
  const pid_t pid = fork();
  if (pid == 0) {
    // dup2 clears close-on-exec on 1 and 2; the pipes' own ends close at the exec.
    dup2(out_pipe[1], STDOUT_FILENO);
    dup2(err_pipe[1], STDERR_FILENO);
    execl("/bin/sh", "sh", "-c", command_line.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out_pipe[1]);
  close(err_pipe[1]);
  if (pid < 0) {
    close(out_pipe[0]);
    close(err_pipe[0]);
    return r;
  }
  pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
  std::string* sinks[2] = {&r.out, &r.err};
  int open_pipes = 2;
  char buf[4096];
  while (open_pipes > 0) {
    if (poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (std::size_t i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || fds[i].revents == 0) continue;
      const ssize_t n = read(fds[i].fd, buf, sizeof buf);
      if (n > 0) {
        sinks[i]->append(buf, static_cast<std::size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        close(fds[i].fd);
        fds[i].fd = -1;  // poll passes over a negative descriptor
        --open_pipes;
      }
    }
  }
  for (const pollfd& f : fds) {
    if (f.fd >= 0) close(f.fd);
  }
  int st = 0;
  while (waitpid(pid, &st, 0) < 0) {
    if (errno != EINTR) return r;
  }
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

}  // namespace dservo::test
