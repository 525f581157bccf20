// The file formats of `dservo-sim run`: telemetry rows, candump lines, summary JSON.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "dservo/sim/run_outputs.hpp"

using namespace dservo::sim;

TEST(RunOutputs, TelemetryRowHasTheHeaderColumnsInShortestRoundTripForm) {
  TelemetryRow r;
  r.cycle = 41;
  r.t_s = 0.042;
  r.joint = 2;
  r.q_rad = 0.1;
  r.qd_rad_s = -1.0 / 3.0;
  r.q_motor_rad = 10.0;
  r.v_c_V = 12.5;
  r.v_a_V = 12.5;
  r.current_A = 1e-20;
  r.d_Nm = -0.0;
  r.drive_state = 4;
  r.brake_engaged = 0;
  r.power_stage = 1;
  char buf[512];
  const std::size_t n = format_telemetry_row(r, buf, sizeof buf);
  EXPECT_EQ(std::string(buf, n),
            "41,0.042,2,0.1,-0.3333333333333333,10,12.5,12.5,1e-20,-0,4,0,1\n");
  EXPECT_EQ(std::string(kTelemetryHeader),
            "cycle,t_s,joint,q_rad,qd_rad_s,q_motor_rad,v_c_V,v_a_V,current_A,d_Nm,"
            "drive_state,brake_engaged,power_stage\n");
  EXPECT_EQ(format_telemetry_row(r, buf, 10), 0u) << "a row that does not fit is not cut";
}

TEST(RunOutputs, CandumpLineIsTheLogFormatCanplayerReads) {
  const std::uint8_t data[] = {0x01, 0xAB, 0x00, 0xFF};
  char buf[128];
  std::size_t n = format_candump_line(1'234'567, "vcan0", 0x181, false, data, 4, buf, sizeof buf);
  EXPECT_EQ(std::string(buf, n), "(1.234567) vcan0 181#01AB00FF\n");
  n = format_candump_line(5, "arm", 0x80, false, data, 0, buf, sizeof buf);
  EXPECT_EQ(std::string(buf, n), "(0.000005) arm 080#\n");
  n = format_candump_line(0, "arm", 0x1ABCDEF, true, data, 1, buf, sizeof buf);
  EXPECT_EQ(std::string(buf, n), "(0.000000) arm 01ABCDEF#01\n");
  EXPECT_EQ(candump_iface("loopback:arm?wait_ms=10&own=1"), "arm");
  EXPECT_EQ(candump_iface("socketcan:vcan0"), "vcan0");
}

TEST(RunOutputs, SummaryJsonHasEveryKeyAndDerivedNumbers) {
  RunSummary s;
  s.mode = "lockstep";
  s.bus = "loopback:x";
  s.cycles = 1000;
  s.period_s = 0.001;
  s.cycle_frames = 5000;
  s.bus_frames = 5010;
  s.cycle_bits = 565'000;
  s.max_cycle_bits = 700;
  s.bitrate_bps = 1'000'000;
  s.wall_time_s = 0.25;
  JointSummary j;
  j.joint = 1;
  j.missed_cycles = 3;
  j.drive.rejected.e2e_wrong_crc = 2;
  j.drive.rejected.mode_mismatch = 1;
  j.drive.faults = 1;
  s.joints.push_back(j);
  const auto js = nlohmann::json::parse(summary_json(s));
  EXPECT_EQ(js["mode"], "lockstep");
  EXPECT_EQ(js["bus"], "loopback:x");
  EXPECT_EQ(js["cycles"], 1000);
  EXPECT_EQ(js["bus_frames"], 5010);
  EXPECT_DOUBLE_EQ(js["bus_frames_per_cycle"].get<double>(), 5.0);
  EXPECT_DOUBLE_EQ(js["bus_bits_per_cycle"].get<double>(), 565.0);
  EXPECT_DOUBLE_EQ(js["bus_load_percent"].get<double>(), 56.5);
  EXPECT_DOUBLE_EQ(js["bus_load_percent_max"].get<double>(), 70.0);
  EXPECT_DOUBLE_EQ(js["real_time_factor"].get<double>(), 4.0);
  EXPECT_TRUE(js.contains("wall_time_s"));
  const auto& jj = js["joints"][0];
  EXPECT_EQ(jj["joint"], 1);
  EXPECT_EQ(jj["missed_cycles"], 3);
  EXPECT_EQ(jj["late_commands"], 0);
  EXPECT_EQ(jj["drive_faults"], 1);
  EXPECT_EQ(jj["frames_rejected"]["e2e_wrong_crc"], 2);
  EXPECT_EQ(jj["frames_rejected"]["total"], 3);
}
