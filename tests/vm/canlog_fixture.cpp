// Writes a small, valid `candump -L` log of joint 1 (and one torque command of joint 2) built
// with the protocol library's own encoders, for canlog_dbc_selftest.py: the Python DBC
// decoder is checked against the C++ frame layouts and E2E, not against itself.
//
//   canlog_fixture OUT.log
//
// Content (the self-test relies on it): boot-ups 0x741 and 0x701; an SDO write of 0x2012 =
// 20000 uV and its answer; NMT start of drive 1; then 30 cycles of SYNC, TPDO1 (position
// 100 k counts, velocity raw 10 k, Operation enabled; TPDO2 in cycle 0) and RPDO1
// (controlword 0x000F, v_c = 0.5 k V at 20000 uV per LSB), both bound to the SYNC counter k + 1;
// NMT stop of controller 0x41, NMT enter pre-operational of drive 1, heartbeat 0x741 "stopped"; one
// RPDO1 of drive 2 with a torque setpoint (kind 1, raw -123).
#include <cstdio>

#include "dservo/protocol/protocol.hpp"

namespace dp = dservo::protocol;

namespace {

FILE* g_out = nullptr;
long g_tick = 0;

void put(const dp::Frame& f) {
  // Timestamps only need to increase; 100 us apart.
  std::fprintf(g_out, "(1700000000.%06ld) vcan0 %03X#", g_tick * 100, static_cast<unsigned>(f.id));
  for (std::size_t i = 0; i < f.len; ++i) std::fprintf(g_out, "%02X", f.data[i]);
  std::fprintf(g_out, "\n");
  ++g_tick;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: canlog_fixture OUT.log\n");
    return 2;
  }
  g_out = std::fopen(argv[1], "w");
  if (!g_out) {
    std::perror(argv[1]);
    return 2;
  }
  const uint8_t drive = 1, controller = 0x41;
  const uint32_t lsb_uV = 20000;
  dp::Frame f;
  dp::nmt::encode_boot_up(controller, f);
  put(f);
  dp::nmt::encode_boot_up(drive, f);
  put(f);
  dp::sdo::encode_request(drive, {dp::sdo::Kind::kDownloadRequest, 0x2012, 0, 4, lsb_uV}, f);
  put(f);
  dp::sdo::encode_response(drive, {dp::sdo::Kind::kDownloadResponse, 0x2012, 0, 0, 0}, f);
  put(f);
  dp::nmt::encode_nmt({dp::nmt::Command::kStart, drive}, f);
  put(f);

  dp::E2ESender st_tx;
  for (int k = 0; k < 30; ++k) {
    dp::sync::encode_sync({true, static_cast<uint8_t>(k + 1)}, f);
    put(f);
    if (k == 0) {
      dp::encode_drive_status(drive, {0x0237, -1, 0}, st_tx, f);
      put(f);
    }
    dp::Feedback fb;
    fb.state = dp::cia402::State::kOperationEnabled;
    fb.position_counts = 100 * k;
    fb.velocity_raw = static_cast<int16_t>(10 * k);
    dp::encode_feedback_bound(drive, fb, static_cast<uint8_t>(k + 1), f);
    put(f);
    dp::Command c;
    c.controlword = 0x000F;
    c.kind = dp::SetpointKind::kVoltage;
    c.setpoint_raw = dp::voltage_to_raw(0.5f * static_cast<float>(k), lsb_uV).raw;
    dp::encode_command_bound(drive, c, static_cast<uint8_t>(k + 1), f);
    put(f);
  }
  dp::nmt::encode_nmt({dp::nmt::Command::kStop, controller}, f);
  put(f);
  dp::nmt::encode_nmt({dp::nmt::Command::kEnterPreOperational, drive}, f);
  put(f);
  dp::nmt::encode_heartbeat(controller, dp::nmt::NodeState::kStopped, f);
  put(f);

  dp::Command t;
  t.controlword = 0x000F;
  t.kind = dp::SetpointKind::kTorque;
  t.setpoint_raw = -123;
  dp::encode_command_bound(2, t, 30, f);  // answering the last SYNC (counter 30)
  put(f);
  return std::fclose(g_out) == 0 ? 0 : 1;
}
