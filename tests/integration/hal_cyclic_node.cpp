// hal_cyclic_node: one end of the HAL integration test.
//   --role sender: every period (PeriodicTimer on CLOCK_MONOTONIC) sends one frame, streams
//     taking turns (id = id_base + stream, its own sequence per stream); counts the echoes;
//     at the end sends an end frame (id 0x7f0) carrying the number of frames sent.
//   --role echo: checks every frame (CRC, sequence: duplicate, late), echoes intact ones on
//     id + 0x200, and after the end frame (and a quiet spell) prints one RESULT line per stream.
// Counting only, no timing assertions; the sender prints its wake-up latency for information.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "dservo/hal/bus_factory.h"
#include "dservo/hal/periodic_timer.h"
#include "dservo/hal/realtime.h"
#include "hal_cyclic_payload.h"

using namespace dservo::hal;

namespace {

constexpr std::uint32_t kEndId = 0x7f0;
constexpr std::uint32_t kEchoOffset = 0x200;
constexpr std::size_t kMaxStreams = 8;
constexpr std::uint32_t kMaxSeq = 1u << 22;

struct StreamCount {
  std::uint64_t received = 0, valid = 0, corrupt = 0, duplicate = 0, late = 0;
  std::int64_t highest = -1;
  std::vector<bool> seen = std::vector<bool>(kMaxSeq);  // allocated before the loop
};

int run_sender(CanBus& bus, long rate_hz, double duration_s, std::size_t streams,
               std::uint32_t id_base) {
  PosixClock clock;
  PeriodicTimer timer(clock, 1'000'000'000 / rate_hz);
  const auto cycles = static_cast<std::uint64_t>(duration_s * static_cast<double>(rate_hz));
  std::vector<std::uint32_t> seq(streams, 0);
  StreamCount echoes;
  std::uint64_t send_failures = 0;
  timer.start();
  for (std::uint64_t c = 0; c < cycles; ++c) {
    timer.wait();
    const auto s = static_cast<std::size_t>(c % streams);
    CanFrame f;
    f.id = id_base + static_cast<std::uint32_t>(s);
    hal_test::put_payload(f, seq[s]++, static_cast<std::uint8_t>(s));
    if (bus.send(f, Timeout::from_ms(5)) != Status::ok) ++send_failures;
    CanFrame e;
    while (bus.receive(e, Timeout::no_wait()) == Status::ok) {
      std::uint32_t n = 0;
      std::uint8_t st = 0;
      if (e.id >= id_base + kEchoOffset && hal_test::get_payload(e, n, st) && n < kMaxSeq &&
          st == 0 && !echoes.seen[n]) {
        echoes.seen[n] = true;
        ++echoes.valid;
      }
    }
  }
  CanFrame end;
  end.id = kEndId;
  end.len = 8;
  std::memcpy(end.data.data(), &cycles, 8);
  const Status es = bus.send(end, Timeout::from_ms(1000));
  // Collect the echoes still on their way.
  CanFrame e;
  while (bus.receive(e, Timeout::from_ms(300)) == Status::ok) {
    std::uint32_t n = 0;
    std::uint8_t st = 0;
    if (e.id >= id_base + kEchoOffset && hal_test::get_payload(e, n, st) && n < kMaxSeq &&
        st == 0 && !echoes.seen[n]) {
      echoes.seen[n] = true;
      ++echoes.valid;
    }
  }
  const LatencyStats& l = timer.latency();
  std::printf(
      "SENDER sent=%llu stream0_sent=%u echoes0=%llu send_failures=%llu overruns=%llu "
      "latency_us min=%.1f mean=%.1f p99<=%.1f max=%.1f end=%s\n",
      static_cast<unsigned long long>(cycles), seq[0],
      static_cast<unsigned long long>(echoes.valid), static_cast<unsigned long long>(send_failures),
      static_cast<unsigned long long>(timer.overruns()), static_cast<double>(l.min_ns()) / 1e3,
      l.mean_ns() / 1e3, static_cast<double>(l.quantile_upper_ns(0.99)) / 1e3,
      static_cast<double>(l.max_ns()) / 1e3, to_string(es));
  return es == Status::ok && send_failures == 0 ? 0 : 1;
}

int run_echo(CanBus& bus, std::size_t streams, std::uint32_t id_base) {
  std::vector<StreamCount> count(streams);
  std::uint64_t total_sent = 0;
  bool ended = false;
  std::uint64_t other = 0;
  for (;;) {
    CanFrame f;
    const Status s = bus.receive(f, ended ? Timeout::from_ms(300) : Timeout::from_ms(30000));
    if (s == Status::timeout) break;  // after the end frame: quiet spell; before: give up
    if (s != Status::ok) {
      std::fprintf(stderr, "echo: receive: %s\n", to_string(s));
      return 1;
    }
    if (f.id == kEndId) {
      std::memcpy(&total_sent, f.data.data(), 8);
      ended = true;
      continue;
    }
    if (f.id < id_base || f.id >= id_base + streams) {
      ++other;
      continue;
    }
    StreamCount& c = count[f.id - id_base];
    ++c.received;
    std::uint32_t seq = 0;
    std::uint8_t stream = 0;
    if (!hal_test::get_payload(f, seq, stream) || stream != f.id - id_base || seq >= kMaxSeq) {
      ++c.corrupt;  // counted and rejected: never echoed, never acted on
      continue;
    }
    if (c.seen[seq]) {
      ++c.duplicate;
      continue;
    }
    c.seen[seq] = true;
    ++c.valid;
    if (static_cast<std::int64_t>(seq) < c.highest) {
      ++c.late;
    } else {
      c.highest = seq;
    }
    CanFrame echo = f;
    echo.id = f.id + kEchoOffset;
    echo.timestamp_ns = 0;
    (void)bus.send(echo, Timeout::from_ms(5));
  }
  if (!ended) {
    std::fprintf(stderr, "echo: no end frame within 30 s of silence\n");
    return 1;
  }
  for (std::size_t s = 0; s < streams; ++s) {
    const std::uint64_t sent = total_sent / streams + (s < total_sent % streams ? 1 : 0);
    const StreamCount& c = count[s];
    const std::uint64_t accounted = c.valid + c.corrupt;
    std::printf(
        "RESULT stream=%zu sent=%llu received=%llu valid=%llu corrupt=%llu "
        "duplicate=%llu late=%llu lost=%llu\n",
        s, static_cast<unsigned long long>(sent), static_cast<unsigned long long>(c.received),
        static_cast<unsigned long long>(c.valid), static_cast<unsigned long long>(c.corrupt),
        static_cast<unsigned long long>(c.duplicate), static_cast<unsigned long long>(c.late),
        static_cast<unsigned long long>(sent > accounted ? sent - accounted : 0));
  }
  std::fflush(stdout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string spec, role;
  long rate_hz = 1000;
  double duration_s = 10;
  std::size_t streams = 1;
  std::uint32_t id_base = 0x100;
  int rt_priority = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const char* v = argv[i + 1];
    if (k == "--bus")
      spec = v;
    else if (k == "--role")
      role = v;
    else if (k == "--rate-hz")
      rate_hz = std::atol(v);
    else if (k == "--duration-s")
      duration_s = std::atof(v);
    else if (k == "--streams")
      streams = static_cast<std::size_t>(std::atol(v));
    else if (k == "--id-base")
      id_base = static_cast<std::uint32_t>(std::strtoul(v, nullptr, 0));
    else if (k == "--rt-priority")
      rt_priority = std::atoi(v);
    else {
      std::fprintf(stderr, "hal_cyclic_node: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  if (spec.empty() || (role != "sender" && role != "echo") || rate_hz <= 0 || streams == 0 ||
      streams > kMaxStreams || id_base + kEchoOffset + streams > kEndId) {
    std::fprintf(stderr,
                 "usage: hal_cyclic_node --bus SPEC --role sender|echo [--rate-hz N] "
                 "[--duration-s S] [--streams N<=8] [--id-base ID] [--rt-priority P]\n");
    return 2;
  }
  if (rt_priority > 0) {
    RtConfig rc;
    rc.fifo_priority = rt_priority;
    rc.lock_memory = true;
    std::fprintf(stderr, "%s", setup_realtime(rc).summary().c_str());
  }
  OpenResult r = open_bus(spec);
  if (!r) {
    std::fprintf(stderr, "hal_cyclic_node: %s\n", r.error.c_str());
    return 1;
  }
  return role == "sender" ? run_sender(*r.bus, rate_hz, duration_s, streams, id_base)
                          : run_echo(*r.bus, streams, id_base);
}
