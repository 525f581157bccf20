// Scenario files (host_sim/scenarios/*.yaml): an arm model, the joints to drive with their
// trajectories and controllers, and the run's timing. Read by `dservo plan` and `dservo run`.
//
// Error contract of load_scenario / parse_scenario: a Scenario is returned only if every value
// is within its own range and within the ranges of what consumes it downstream: the model
// (the driven joints exist, targets and initial angles inside the joint limits), the firmware
// configuration reader (period, trajectory timing, the speed limit the move needs, filter,
// design ranges: firmware/app/src/config.hpp) and the simulator. Everything else throws
// ScenarioError, whose what() reads "FILE:LINE: FIELD: rule" (FILE the scenario; a model that
// fails names the model's own file and line after it). No other exception leaves them
// (std::bad_alloc aside): not yaml-cpp's, not std::filesystem's.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace dservo::tools {

class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct TrajectorySpec {
  std::string type = "quintic";  // quintic | trapezoid
  double q0_rad = 0, q1_rad = 0, t0_s = 0, duration_s = 1, cruise_rad_s = 0;
};

struct ControllerSpec {
  int scheme = 2;
  double omega_n_rad_s = 0, zeta = 0;
  double T_P_s = 0;         // scheme 1
  double X_R = 0;           // scheme 3, absolute, or
  double X_R_ratio = 0;     // scheme 3: X_R / (omega_n^2 / k_m) = 1 + k_m K_A k_TA
  double T_A_s = 0;         // scheme 3; 0 = T_m
  double svf_omega_nf_rad_s = 0, svf_zeta_f = 1.0;
  bool feedforward = true;        // (27)-(29)
  bool model_feedforward = false; // the planned coupling torque (7)
  double v_max_V = 0;             // 0: the drive's amplifier limit
  std::string scalar = "double";  // the firmware's scalar set: double | float | fixed
  std::string velocity = "measured";  // measured (the drive's) | filter (the state variable filter's)
};

// The firmware's limits of a joint where the scenario narrows the model's (a fault scenario:
// a move that crosses its own limit). Unset: the model's joint limits and
// firmware_speed_limit_rad_s of the move.
struct LimitsSpec {
  std::optional<double> q_min_rad, q_max_rad, qdot_max_rad_s;
};

struct JointSpec {
  int joint = 0;  // 1-based index into the model
  TrajectorySpec trajectory;
  ControllerSpec controller;
  LimitsSpec limits;
};

// A fault the simulator injects (scenario key `faults:`, and `inject_frames:`, key
// inject_frames, option --inject-frame): one `dservo-sim run` option.
struct SimFaultSpec {
  std::string key;     // the scenario key, e.g. frozen_encoder
  std::string option;  // the dservo-sim run option it becomes, e.g. --frozen-encoder
  std::string value;   // the option's value, e.g. 3:800:200
  int line = 0;
};

// A fault the loopback bus injects (scenario key `bus_faults:`): one `dservo-canbus --fault`
// rule, e.g. duplicate:rate=0.01,id=0x200,mask=0x7f8.
struct BusFaultSpec {
  std::string rule;
  int line = 0;
};

// What a fault scenario declares as its outcome (scenario key `expect:`). A run meets it when
// each expected fault fired in its window, nothing else went wrong, and no joint lagged more
// than the maxima (tools/dservo/README.md, "The outcome of a run").
struct ExpectedFault {
  int joint = 0;
  std::vector<std::string> kinds;  // any one of them
  long first_cycle = 0, last_cycle = 0;
  int line = 0;
};
struct Expectation {
  std::vector<ExpectedFault> faults;
  long late_commands_max = 0, missed_cycles_max = 0;  // per joint
};

struct Scenario {
  std::string file;   // as given
  std::string dir;    // folder of the file (relative paths resolve against it)
  std::string name;
  std::string model;  // resolved path
  double period_s = 1e-3;
  double duration_s = 1.0;
  std::string mode = "lockstep";  // lockstep | realtime
  double bus_bitrate = 1e6;
  std::vector<JointSpec> joints;
  bool has_payload_change = false;
  double payload_change_time_s = 0, payload_change_mass_kg = 0;
  std::vector<double> initial_q_rad;  // optional, all joints; default: each driven joint's q0, else 0
  int model_dof = 0;                  // joints of the model (checked when the scenario is read)
  std::vector<int> joint_lines;       // line of each entry of `joints` (for later messages)
  std::vector<SimFaultSpec> sim_faults;
  std::vector<BusFaultSpec> bus_faults;
  unsigned long long bus_fault_seed = 1;
  Expectation expect;
  double cycle_deadline_ms = 0;  // lockstep: the simulator's wall-clock wait for a cycle; 0 = its default

  long cycles() const;  // the run's SYNC cycles: duration / period
  bool drives(int joint) const;
};

// The simulator's fault injections a scenario can name under `faults:`, one entry each: the
// scenario key, the `dservo-sim run` option and the simulator's name of the kind, and the
// fields that make its value ("KIND:FIELD=V,FIELD=V", the text of --inject-fault). Adding an
// injection is adding an entry.
struct SimFaultField {
  const char* name;
  const char* sim_name;  // the field's name in the simulator's text
  double lo, hi;    // allowed range; cycle fields are checked against the run's cycles instead
  bool integer;
  bool is_cycle;    // a cycle of the run: [0, cycles - 1]
  bool is_joint;    // a driven joint of the scenario
};
struct SimFaultKind {
  const char* key;
  const char* option;
  const char* sim_kind;
  std::vector<SimFaultField> fields;
  const char* what;
};
const std::vector<SimFaultKind>& sim_fault_kinds();

Scenario load_scenario(const std::string& path);
// The same from text; `file_name` is used in messages and relative model paths resolve
// against its folder.
Scenario parse_scenario(const std::string& yaml_text, const std::string& file_name);

// The speed limit the firmware configuration of a joint gets for its move (a fault, not a
// clamp): twice the move's peak speed, and at least 1 rad/s.
double firmware_speed_limit_rad_s(const TrajectorySpec& t);

}  // namespace dservo::tools
