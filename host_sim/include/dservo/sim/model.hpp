// Robot models as data: a serial chain of revolute joints with its drives (gear, motor,
// amplifier, encoder), read from a YAML file (format: host_sim/README.md).
//
// Conventions: SI units, angles in rad. Standard Denavit-Hartenberg frames: frame l is fixed
// to link l (l = 1..n), frame 0 is the base; joint l turns link l about z_{l-1}.
// Errors are exceptions (ModelError): this is host code, never firmware.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "dservo/sim/types.hpp"

namespace dservo::sim {

/// A model file or model value that breaks a rule. what() reads
/// "<file>:<line>: <field> = <value>: <rule>" (line omitted for models built in code).
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Standard DH parameters of one joint: A = Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha).
struct DhParams {
  double a_m = 0.0;
  double alpha_rad = 0.0;
  double d_m = 0.0;
  double theta_offset_rad = 0.0;
};

/// Mass properties of a rigid body; the centre of mass and the inertia about the centre of
/// mass are expressed in the frame of the link that carries the body.
struct MassProperties {
  double mass_kg = 0.0;
  Vec3 com_m = Vec3::Zero();
  Mat3 inertia_kg_m2 = Mat3::Zero();
};

enum class VelocitySource {
  kTachometer,  ///< the true motor velocity (optionally quantized / noisy)
  kEncoder,     ///< encoder counts differentiated over one control period
};

/// One joint's drive: gear (2), motor and amplifier (3)-(6), Fig. 2 of the paper, encoder.
/// Motor-side quantities are per motor shaft; q_m = k_r q.
struct Drive {
  /// k_r of (2), signed: a negative ratio means the motor turns against the joint.
  double gear_ratio = 1.0;
  /// I_m: rotor inertia about its own spin axis.
  double rotor_inertia_kg_m2 = 0.0;
  /// Rotor inertia about an axis across the spin axis (only felt when the carrying link
  /// turns about such an axis). 0 unless the file says otherwise.
  double rotor_transverse_inertia_kg_m2 = 0.0;
  /// F_m of (3), motor side.
  double viscous_Nm_s_rad = 0.0;
  /// Coulomb friction magnitudes at the motor for positive / negative motor velocity.
  double coulomb_pos_Nm = 0.0;
  double coulomb_neg_Nm = 0.0;
  /// The Coulomb step is smoothed as tanh(w_m / w_s) so that RK4 sees a continuous
  /// right-hand side; w_s is this value (motor side).
  double coulomb_smoothing_rad_s = 1.0;
  double R_a_ohm = 1.0;          ///< armature resistance (inductance neglected, as in the paper)
  double k_t_Nm_A = 1.0;         ///< torque constant
  double k_v_V_s_rad = 1.0;      ///< voltage (back-EMF) constant
  double G_v = 1.0;              ///< amplifier voltage gain, v_a = G_v v_c before saturation
  double V_max_V = 1.0;          ///< amplifier output saturation |v_a| <= V_max
  double I_max_A = 1.0;          ///< amplifier current limit |i| <= I_max
  std::int64_t encoder_cpr = 1;  ///< encoder counts per motor revolution
  VelocitySource velocity_source = VelocitySource::kTachometer;
  double tacho_resolution_rad_s = 0.0;  ///< 0: the tachometer is not quantized
  double tacho_noise_rad_s = 0.0;       ///< standard deviation; 0: no noise
  double motor_mass_kg = 0.0;           ///< motor (stator + rotor), lumped at motor_position_m
  /// Link that carries the motor: 0 = base, l = link l. For joint l (1-based) it is at most
  /// l - 1; the default l - 1 puts the motor at the joint, on the preceding link.
  int carrier_link = 0;
  Vec3 motor_position_m = Vec3::Zero();  ///< rotor centre, in the carrier's frame
  Vec3 motor_axis = Vec3::UnitZ();       ///< rotor spin axis (unit), in the carrier's frame
  /// What a disabled amplifier does: false (the default) opens the power stage (armature
  /// current 0 at once, inductance neglected); true shorts the armature (0 V: the back-EMF
  /// brakes the motor, i = −k_v ω_m / R_a).
  bool dynamic_braking = false;
};

/// The joint's holding brake (joint side). Engaged: it holds the joint at rest against any
/// net torque up to holding_torque_Nm (static friction), beyond that the joint slips against a
/// kinetic torque of holding_torque_Nm opposing the motion. A command takes effect after the
/// delay (time from command to effect). A joint without a `brake:` entry has none (0 N·m).
struct Brake {
  double holding_torque_Nm = 0.0;
  double engage_delay_s = 0.0;   ///< command "engage" to the brake holding
  double release_delay_s = 0.0;  ///< command "release" to the brake free
};

struct Joint {
  std::string name;
  DhParams dh;
  double q_min_rad = -3.141592653589793;
  double q_max_rad = 3.141592653589793;
  MassProperties link;  ///< in this joint's link frame (frame l)
  Drive drive;
  Brake brake;
};

/// A payload rigidly fixed to the last link (a point mass when the inertia is zero).
using Payload = MassProperties;

struct PayloadChange {
  double time_s = 0.0;
  Payload payload;
};

struct ArmModel {
  std::string name;
  std::string source;  ///< file the model came from ("" for models built in code)
  Vec3 gravity_m_s2 = Vec3(0.0, 0.0, -9.81);  ///< in the base frame
  std::vector<Joint> joints;
  Payload payload;  ///< initial payload (mass 0: none)
  bool has_payload_change = false;
  PayloadChange payload_change;

  int dof() const { return static_cast<int>(joints.size()); }
};

/// Reads and validates a model file. The error contract of both readers: a model is returned
/// only if every field is within its rule (model_rules.hpp); anything else, including a file
/// that cannot be read, a directory, YAML syntax, a duplicate or non-scalar key and a value of
/// the wrong type, throws ModelError whose what() starts with the file name (and line) and
/// names the field. No other exception leaves these functions (std::bad_alloc aside).
ArmModel load_model_file(const std::string& path);
/// Same, from text; `name_for_errors` stands for the file name in messages.
ArmModel load_model_string(const std::string& yaml_text, const std::string& name_for_errors);
/// Checks the rules of the file format on a model built in code. Throws ModelError.
void validate_model(const ArmModel& model);

}  // namespace dservo::sim
