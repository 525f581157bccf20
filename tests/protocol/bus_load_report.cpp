// Prints the per-cycle bus load of the protocol for 2, 3 and 6 joints on classic CAN and CAN FD,
// computed by dservo::protocol::bus (the table in firmware/protocol/README.md).
#include <cstdio>
#include <initializer_list>

#include "dservo/protocol/bus_load.hpp"

namespace bus = dservo::protocol::bus;

int main() {
  std::printf("frame worst case: classic 0/1/6/8 bytes = %u/%u/%u/%u bits; ",
              bus::classic_frame_bits(0), bus::classic_frame_bits(1), bus::classic_frame_bits(6),
              bus::classic_frame_bits(8));
  const auto fd8 = bus::fd_frame_bits(8);
  const auto fd6 = bus::fd_frame_bits(6);
  const auto fd1 = bus::fd_frame_bits(1);
  std::printf("FD 1/6/8 bytes = %u+%u / %u+%u / %u+%u bits (nominal+data)\n\n", fd1.nominal_bits,
              fd1.data_bits, fd6.nominal_bits, fd6.data_bits, fd8.nominal_bits, fd8.data_bits);
  struct Bus {
    const char* name;
    bus::BusConfig cfg;
  };
  const Bus buses[] = {
      {"classic 1 Mbit/s", {bus::BusKind::kClassic, 1'000'000, 1'000'000}},
      {"classic 500 kbit/s", {bus::BusKind::kClassic, 500'000, 500'000}},
      {"FD 1 M / 2 Mbit/s", {bus::BusKind::kFd, 1'000'000, 2'000'000}},
      {"FD 1 M / 5 Mbit/s", {bus::BusKind::kFd, 1'000'000, 5'000'000}},
      {"FD 1 M / 8 Mbit/s", {bus::BusKind::kFd, 1'000'000, 8'000'000}},
      {"FD 500 k / 2 Mbit/s", {bus::BusKind::kFd, 500'000, 2'000'000}},
  };
  std::printf(
      "| bus | joints | frames | bits (nominal + data) | busy per 1 ms cycle | load | fits | "
      "spare 8-byte frames | max joints |\n|---|---|---|---|---|---|---|---|---|\n");
  for (const Bus& b : buses) {
    for (uint8_t j : {uint8_t{2}, uint8_t{3}, uint8_t{6}}) {
      bus::CycleTraffic t;
      t.joints = j;
      const auto l = bus::cycle_load(t, b.cfg);
      std::printf("| %s | %u | %u | %u + %u | %llu.%03llu us | %u.%02u %% | %s | %u | %u |\n",
                  b.name, j, l.frames, l.nominal_bits, l.data_bits,
                  static_cast<unsigned long long>(l.busy_ns / 1000u),
                  static_cast<unsigned long long>(l.busy_ns % 1000u), l.load_permyriad / 100u,
                  l.load_permyriad % 100u, l.fits ? "yes" : "no", bus::event_frame_margin(t, b.cfg),
                  bus::max_joints(t, b.cfg));
    }
  }
  return 0;
}
