// The lockstep cycle's bus traffic without the work around it: one process in the simulator's
// place (SYNC, then one 8-byte TPDO1 per joint, with its own frames back as the simulator
// asks for them for its bus log) and one process per joint in the firmware's place (SYNC and
// its TPDO1 in, one 6-byte RPDO1 out). Nothing is computed, so cycles per second measure the
// bus path alone: process hops, wake-ups and the broker. A figure for people (system_bench.sh),
// not a test.
//   hal_lockstep_pattern --bus loopback:NAME [--joints 3] [--cycles 5000]
// Prints "cycles=N wall_s=S cycles_per_s=R" and exits 0 if every cycle got every answer.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "dservo/hal/bus_factory.h"

namespace {

using namespace dservo::hal;

constexpr Timeout kWait = Timeout::from_ms(2000);

int joint(const std::string& spec, std::uint32_t j, long cycles) {
  OpenResult r = open_bus(spec);
  if (!r) {
    std::fprintf(stderr, "joint %u: %s\n", j, r.error.c_str());
    return 1;
  }
  CanFilterTable t;
  (void)t.add(CanFilter{0x080, 0x7ff, 0});
  (void)t.add(CanFilter{0x180 + j, 0x7ff, 0});
  (void)r.bus->set_filters(t);
  CanFrame answer;
  answer.id = 0x200 + j;
  answer.len = 6;
  for (long k = 0; k < cycles; ++k) {
    CanFrame f;
    do {
      if (r.bus->receive(f, kWait) != Status::ok) return 2;
    } while (f.id != 0x080);
    do {
      if (r.bus->receive(f, kWait) != Status::ok) return 2;
    } while (f.id != 0x180 + j);
    answer.data[0] = f.data[0];
    if (r.bus->send(answer, kWait) != Status::ok) return 2;
  }
  CanFrame f;
  (void)r.bus->receive(f, Timeout::from_ms(200));  // the last answer goes out with the report
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string spec;
  std::uint32_t joints = 3;
  long cycles = 5000;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--bus") {
      spec = argv[i + 1];
    } else if (a == "--joints") {
      joints = static_cast<std::uint32_t>(std::atoi(argv[i + 1]));
    } else if (a == "--cycles") {
      cycles = std::atol(argv[i + 1]);
    }
  }
  if (spec.empty() || joints < 1 || joints > 6 || cycles < 1) {
    std::fprintf(stderr, "usage: hal_lockstep_pattern --bus SPEC [--joints 1..6] [--cycles N]\n");
    return 2;
  }
  std::vector<pid_t> kids;
  for (std::uint32_t j = 1; j <= joints; ++j) {
    const pid_t pid = fork();
    if (pid == 0) _exit(joint(spec, j, cycles));
    kids.push_back(pid);
  }
  OpenResult r = open_bus(spec + (spec.find('?') == std::string::npos ? "?own=1" : "&own=1"));
  if (!r) {
    std::fprintf(stderr, "holder: %s\n", r.error.c_str());
    for (pid_t p : kids) kill(p, SIGTERM);
    return 1;
  }
  usleep(200000);  // the joints connect and set their filters
  const auto t0 = std::chrono::steady_clock::now();
  long done = 0;
  bool ok = true;
  for (long k = 0; k < cycles && ok; ++k) {
    CanFrame s;
    s.id = 0x080;
    ok = r.bus->send(s, kWait) == Status::ok;
    for (std::uint32_t j = 1; j <= joints && ok; ++j) {
      CanFrame t;
      t.id = 0x180 + j;
      t.len = 8;
      t.data[0] = static_cast<std::uint8_t>(k);
      ok = r.bus->send(t, kWait) == Status::ok;
    }
    std::uint32_t answers = 0;
    while (ok && answers < joints) {
      CanFrame f;
      ok = r.bus->receive(f, kWait) == Status::ok;
      if (ok && (f.id & 0x780) == 0x200) {
        ok = f.data[0] == static_cast<std::uint8_t>(k);
        ++answers;
      }
    }
    if (ok) ++done;
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int status = 0;
  for (pid_t p : kids) {
    int st = 0;
    if (waitpid(p, &st, 0) != p || !WIFEXITED(st) || WEXITSTATUS(st) != 0) status = 1;
  }
  std::printf("cycles=%ld wall_s=%.3f cycles_per_s=%.0f\n", done, wall,
              wall > 0 ? static_cast<double>(done) / wall : 0.0);
  return ok && status == 0 ? 0 : 1;
}
