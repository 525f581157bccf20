// dservo-canbus: the broker of a loopback CAN bus.
#include <signal.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "dservo/hal/can.h"
#include "dservo/hal/loopback.h"

namespace {

dservo::hal::LoopbackBroker* g_broker = nullptr;

void on_signal(int) {
  if (g_broker != nullptr) g_broker->stop();
}

void usage() {
  std::fprintf(
      stderr,
      "usage: dservo-canbus NAME [options]      serve loopback bus NAME (spec loopback:NAME)\n"
      "       dservo-canbus NAME --stats        print the statistics of a running broker\n"
      "options:\n"
      "  --bitrate BPS         timing model on: frames take their worst-case bit time at BPS\n"
      "  --data-bitrate BPS    CAN FD data phase bitrate (with BRS), default 2000000\n"
      "  --fault RULE          inject faults, e.g. drop:rate=0.01,id=0x100,mask=0x7ff\n"
      "                        kinds drop|corrupt|duplicate|delay (delay needs us=N or ms=N)\n"
      "  --seed N              seed of the fault RNG (default 1)\n"
      "  --virtual-time        lockstep: run the bus on the SYNC producer's clock, not the wall\n"
      "                        clock; frames go as soon as every node has reacted (waves)\n"
      "  --sync-period-us N    virtual time: the SYNC period (default 1000)\n"
      "  --sync-id ID          virtual time: the SYNC's standard id (default 0x080)\n"
      "  --settle-timeout-ms MS  virtual time: wall-clock time after which a node that has not\n"
      "                        settled is treated as stalled (default 1000)\n"
      "  --wall-clock          run on the wall clock even if --virtual-time is given (so does\n"
      "                        the environment DSERVO_CANBUS_CLOCK=wall: before/after runs)\n"
      "  --idle-exit-ms MS     exit MS after the last node left\n"
      "  --die-with-parent     exit when the parent process dies (no orphan brokers)\n"
      "  --ready-fd FD         write one byte to FD once the socket is bound\n"
      "  -v                    log nodes joining and leaving\n"
      "On exit (SIGINT/SIGTERM/idle) prints one statistics line on stderr.\n");
}

bool parse_u32(const char* s, std::uint32_t& out) {
  char* end = nullptr;
  const unsigned long v = std::strtoul(s, &end, 0);
  if (*s == '\0' || *end != '\0' || v == 0 || v > 100000000ul) return false;
  out = static_cast<std::uint32_t>(v);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace dservo::hal;
  if (argc < 2 || std::strcmp(argv[1], "-h") == 0 || std::strcmp(argv[1], "--help") == 0) {
    usage();
    return argc < 2 ? 2 : 0;
  }
  BrokerConfig config;
  config.name = argv[1];
  int ready_fd = -1;
  bool wall_clock = false;
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "dservo-canbus: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--stats") {
      BusStats s;
      const Status st = query_loopback_stats(config.name, s, Timeout::from_ms(2000));
      if (st != Status::ok) {
        std::fprintf(stderr, "dservo-canbus %s: no statistics (%s)\n", config.name.c_str(),
                     to_string(st));
        return 1;
      }
      std::printf("%s\n", format_stats(s, config.model.timing).c_str());
      return 0;
    } else if (a == "--bitrate") {
      config.model.timing.enabled = true;
      if (!parse_u32(value(), config.model.timing.nominal_bitrate)) {
        std::fprintf(stderr, "dservo-canbus: bad --bitrate\n");
        return 2;
      }
    } else if (a == "--data-bitrate") {
      if (!parse_u32(value(), config.model.timing.data_bitrate)) {
        std::fprintf(stderr, "dservo-canbus: bad --data-bitrate\n");
        return 2;
      }
    } else if (a == "--fault") {
      std::string error;
      if (config.model.rule_count == kMaxFaultRules) {
        std::fprintf(stderr, "dservo-canbus: at most %zu --fault rules\n", kMaxFaultRules);
        return 2;
      }
      if (!parse_fault_rule(value(), config.model.rules[config.model.rule_count], error)) {
        std::fprintf(stderr, "dservo-canbus: %s\n", error.c_str());
        return 2;
      }
      ++config.model.rule_count;
    } else if (a == "--seed") {
      config.model.seed = std::strtoull(value(), nullptr, 0);
    } else if (a == "--virtual-time") {
      config.virtual_time.enabled = true;
    } else if (a == "--wall-clock") {
      wall_clock = true;
    } else if (a == "--sync-period-us") {
      std::uint32_t us = 0;
      if (!parse_u32(value(), us)) {
        std::fprintf(stderr, "dservo-canbus: bad --sync-period-us (1..100000000)\n");
        return 2;
      }
      config.virtual_time.sync_period_ns = static_cast<std::int64_t>(us) * 1000;
    } else if (a == "--sync-id") {
      char* end = nullptr;
      const char* v = value();
      const unsigned long id = std::strtoul(v, &end, 0);
      if (*v == '\0' || *end != '\0' || id > dservo::hal::kCanStdIdMask) {
        std::fprintf(stderr, "dservo-canbus: bad --sync-id (a standard id, 0..0x7ff)\n");
        return 2;
      }
      config.virtual_time.sync_id = static_cast<std::uint32_t>(id);
    } else if (a == "--settle-timeout-ms") {
      std::uint32_t ms = 0;
      if (!parse_u32(value(), ms)) {
        std::fprintf(stderr, "dservo-canbus: bad --settle-timeout-ms\n");
        return 2;
      }
      config.virtual_time.settle_timeout_ns = static_cast<std::int64_t>(ms) * 1000000;
    } else if (a == "--idle-exit-ms") {
      config.idle_exit_ms = std::atoi(value());
    } else if (a == "--die-with-parent") {
      (void)prctl(PR_SET_PDEATHSIG, SIGTERM);
      if (getppid() == 1) return 1;  // the parent is already gone
    } else if (a == "--ready-fd") {
      ready_fd = std::atoi(value());
    } else if (a == "-v") {
      config.verbose = true;
    } else {
      std::fprintf(stderr, "dservo-canbus: unknown option %s\n", a.c_str());
      usage();
      return 2;
    }
  }
  const char* clock = std::getenv("DSERVO_CANBUS_CLOCK");
  if (clock != nullptr && std::strcmp(clock, "wall") == 0) wall_clock = true;
  if (clock != nullptr && std::strcmp(clock, "wall") != 0 && std::strcmp(clock, "virtual") != 0) {
    std::fprintf(stderr, "dservo-canbus: DSERVO_CANBUS_CLOCK=%s: use wall or virtual\n", clock);
    return 2;
  }
  if (wall_clock) config.virtual_time.enabled = false;
  std::string error;
  auto broker = LoopbackBroker::create(config, error);
  if (!broker) {
    std::fprintf(stderr, "dservo-canbus: %s\n", error.c_str());
    return 1;
  }
  g_broker = broker.get();
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
  if (ready_fd >= 0) {
    const char c = 'R';
    (void)!write(ready_fd, &c, 1);
    close(ready_fd);
  }
  if (config.verbose) {
    std::fprintf(stderr, "dservo-canbus %s: serving on %s\n", config.name.c_str(),
                 config.virtual_time.enabled ? "virtual time" : "the wall clock");
  }
  const int rc = broker->run();
  std::fprintf(stderr, "dservo-canbus %s: %s\n", config.name.c_str(), broker->stats_line().c_str());
  g_broker = nullptr;
  return rc;
}
