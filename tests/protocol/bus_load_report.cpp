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
  // The budget of the commanded servo: worst case per 1 ms cycle of each bus, frames placed
  // by the protocol's slot rules (firmware/protocol/README.md, "Bus budget").
  std::printf(
      "\n| bus | carries | joints | knot period P | slot period S | frames in the worst cycle | "
      "bits (nominal + data) | busy | load | <= 85 %% |\n"
      "|---|---|---|---|---|---|---|---|---|---|\n");
  const bus::BusConfig classic{bus::BusKind::kClassic, 1'000'000, 1'000'000};
  const bus::BusConfig fd5{bus::BusKind::kFd, 1'000'000, 5'000'000};
  auto row = [](const char* name, const char* carries, unsigned joints, const char* p,
                const char* s, const bus::ScheduleLoad& l) {
    std::printf("| %s | %s | %u | %s | %s | %u | %u + %u | %llu.%03llu us | %u.%02u %% | %s |\n",
                name, carries, joints, p, s, l.frames, l.nominal_bits, l.data_bits,
                static_cast<unsigned long long>(l.busy_ns / 1000u),
                static_cast<unsigned long long>(l.busy_ns % 1000u), l.load_permyriad / 100u,
                l.load_permyriad % 100u, l.within_85 ? "yes" : "no");
  };
  struct Sys {
    uint8_t joints, p, s;
  };
  const Sys sys[] = {{3, 1, 3}, {3, 2, 3}, {3, 2, 6}, {3, 4, 3}, {6, 2, 6}, {6, 4, 6}, {6, 8, 6}};
  for (const Sys& x : sys) {
    char p[8], s[8];
    std::snprintf(p, sizeof p, "%u ms", x.p);
    std::snprintf(s, sizeof s, "%u", x.s);
    row("system, classic 1 Mbit/s", "supervisor <-> joints", x.joints, p, s,
        bus::schedule_load(bus::system_bus_schedule({x.joints, x.p, x.s}), classic));
  }
  struct Drv {
    const char* name;
    bus::BusConfig cfg;
    uint8_t joints;
    bool slotted;
  };
  const Drv drv[] = {
      {"drive, classic 1 Mbit/s", classic, 2, true},  {"drive, classic 1 Mbit/s", classic, 3, true},
      {"drive, classic 1 Mbit/s", classic, 3, false}, {"drive, classic 1 Mbit/s", classic, 6, true},
      {"drive, FD 1 M / 5 Mbit/s", fd5, 3, true},      {"drive, FD 1 M / 5 Mbit/s", fd5, 6, true},
      {"drive, FD 1 M / 5 Mbit/s", fd5, 6, false},
  };
  for (const Drv& d : drv) {
    row(d.name, d.slotted ? "controllers <-> drives, events slotted"
                          : "controllers <-> drives, events unslotted",
        d.joints, "-", d.slotted ? "joints" : "-",
        bus::schedule_load(bus::drive_bus_schedule({d.joints, d.slotted}), d.cfg));
  }
  row("shared, classic 1 Mbit/s", "both roles on one bus", 1, "4 ms", "6",
      bus::schedule_load(bus::shared_bus_schedule({1, true}, {1, 4, 6}), classic));
  for (uint8_t j : {uint8_t{2}, uint8_t{3}}) {
    row("shared, FD 1 M / 5 Mbit/s", "both roles on one bus", j, "4 ms", "6",
        bus::schedule_load(bus::shared_bus_schedule({j, true}, {j, 4, 6}), fd5));
  }
  return 0;
}
