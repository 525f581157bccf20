// Model files: YAML reading (yaml-cpp) and the validation rules of the format.
#include <yaml-cpp/yaml.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <initializer_list>
#include <optional>
#include <sstream>
#include <string>

#include "dservo/input/input.hpp"
#include "dservo/sim/model.hpp"
#include "model_rules.hpp"

namespace dservo::sim {
namespace {

using detail::Range;

std::string join_path(const std::string& base, const std::string& key) {
  return base.empty() ? key : base + "." + key;
}

bool is_psd_inertia(const Mat3& inertia) {
  if (!inertia.allFinite()) return false;
  if ((inertia - inertia.transpose()).cwiseAbs().maxCoeff() > 1e-12) return false;
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(inertia, Eigen::EigenvaluesOnly);
  const double scale = std::max(1.0, inertia.cwiseAbs().maxCoeff());
  return eig.eigenvalues().minCoeff() >= -1e-12 * scale;
}

// Reads one file, remembering its name so that every error can say where it is.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const YAML::Node& at, const std::string& message) const {
    std::ostringstream s;
    s << file_;
    // Always a line (1 where the node has none, e.g. an empty document): "FILE:LINE: ...".
    s << ":" << (at.IsDefined() && at.Mark().line >= 0 ? at.Mark().line + 1 : 1);
    s << ": " << message;
    throw ModelError(s.str());
  }

  [[noreturn]] void fail_value(const YAML::Node& at, const std::string& path,
                               const std::string& rule) const {
    fail(at, path + " = " + scalar_text(at) + ": " + rule);
  }

  static std::string scalar_text(const YAML::Node& node) {
    if (node.IsScalar()) return node.Scalar();
    if (node.IsSequence()) return "[...]";
    if (node.IsMap()) return "{...}";
    return "null";
  }

  // Unknown keys are errors: a misspelt optional field must not fall back to its default.
  void check_keys(const YAML::Node& map, const std::string& path,
                  std::initializer_list<const char*> allowed) const {
    for (auto it = map.begin(); it != map.end(); ++it) {
      const std::string key = it->first.Scalar();
      bool known = false;
      for (const char* a : allowed) known = known || key == a;
      if (!known) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        // Printable: a key may hold any byte.
        fail(it->first, join_path(path, input::excerpt(key)) + ": unknown key (allowed here: " + list + ")");
      }
    }
  }

  YAML::Node map(const YAML::Node& parent, const std::string& parent_path, const char* key,
                 bool required) const {
    const YAML::Node node = parent[key];
    const std::string path = join_path(parent_path, key);
    if (!node.IsDefined()) {
      if (required) fail(parent, path + ": missing (required mapping)");
      return node;
    }
    if (!node.IsMap()) fail_value(node, path, "must be a mapping");
    return node;
  }

  double number(const YAML::Node& parent, const std::string& parent_path, const char* key,
                const Range& range, std::optional<double> fallback) const {
    const YAML::Node node = parent[key];
    const std::string path = join_path(parent_path, key);
    if (!node.IsDefined()) {
      if (!fallback) fail(parent, path + ": missing (required, " + range.describe() + ")");
      return *fallback;
    }
    return number_node(node, path, range);
  }

  double number_node(const YAML::Node& node, const std::string& path, const Range& range) const {
    if (!node.IsScalar()) fail_value(node, path, "must be a number, " + range.describe());
    double x = 0.0;
    try {
      x = node.as<double>();
    } catch (const YAML::Exception&) {
      fail_value(node, path, "must be a number, " + range.describe());
    }
    if (!range.contains(x)) fail_value(node, path, range.describe());
    return x;
  }

  std::int64_t integer(const YAML::Node& parent, const std::string& parent_path, const char* key,
                       const Range& range) const {
    const YAML::Node node = parent[key];
    const std::string path = join_path(parent_path, key);
    if (!node.IsDefined()) {
      fail(parent, path + ": missing (required, an integer that " + range.describe() + ")");
    }
    const double x = number_node(node, path, range);
    if (std::floor(x) != x) fail_value(node, path, "must be an integer, " + range.describe());
    return static_cast<std::int64_t>(x);
  }

  Vec3 vec3(const YAML::Node& parent, const std::string& parent_path, const char* key,
            const Range& range, std::optional<Vec3> fallback) const {
    const YAML::Node node = parent[key];
    const std::string path = join_path(parent_path, key);
    if (!node.IsDefined()) {
      if (!fallback) fail(parent, path + ": missing (required, a list of 3 numbers)");
      return *fallback;
    }
    if (!node.IsSequence() || node.size() != 3) {
      fail_value(node, path, "must be a list of 3 numbers, each " + range.describe());
    }
    Vec3 v;
    for (std::size_t k = 0; k < 3; ++k) {
      v[static_cast<Eigen::Index>(k)] =
          number_node(node[k], path + "[" + std::to_string(k) + "]", range);
    }
    return v;
  }

  std::string string(const YAML::Node& parent, const std::string& parent_path, const char* key,
                     std::optional<std::string> fallback) const {
    const YAML::Node node = parent[key];
    const std::string path = join_path(parent_path, key);
    if (!node.IsDefined()) {
      if (!fallback) fail(parent, path + ": missing (required string)");
      return *fallback;
    }
    if (!node.IsScalar()) fail_value(node, path, "must be a string");
    return node.Scalar();
  }

  // Inertia about the centre of mass as {xx, yy, zz, xy, xz, yz}; products default to 0.
  Mat3 inertia(const YAML::Node& parent, const std::string& parent_path, const char* key,
               bool required) const {
    const YAML::Node node = map(parent, parent_path, key, required);
    const std::string path = join_path(parent_path, key);
    if (!node.IsDefined()) return Mat3::Zero();
    check_keys(node, path, {"xx", "yy", "zz", "xy", "xz", "yz"});
    const double xx = number(node, path, "xx", detail::kInertia, std::nullopt);
    const double yy = number(node, path, "yy", detail::kInertia, std::nullopt);
    const double zz = number(node, path, "zz", detail::kInertia, std::nullopt);
    const double xy = number(node, path, "xy", detail::kInertia, 0.0);
    const double xz = number(node, path, "xz", detail::kInertia, 0.0);
    const double yz = number(node, path, "yz", detail::kInertia, 0.0);
    Mat3 m;
    m << xx, xy, xz, xy, yy, yz, xz, yz, zz;
    if (!is_psd_inertia(m)) fail(node, path + ": " + detail::kInertiaRule);
    return m;
  }

  MassProperties mass_properties(const YAML::Node& node, const std::string& path,
                                 bool com_required) const {
    check_keys(node, path, {"mass_kg", "com_m", "inertia_kg_m2"});
    MassProperties mp;
    mp.mass_kg = number(node, path, "mass_kg", detail::kMass, std::nullopt);
    mp.com_m = vec3(node, path, "com_m", detail::kLength,
                    com_required ? std::nullopt : std::optional<Vec3>(Vec3::Zero()));
    mp.inertia_kg_m2 = inertia(node, path, "inertia_kg_m2", com_required);
    return mp;
  }

  Drive drive(const YAML::Node& node, const std::string& path, int joint_index) const {
    check_keys(node, path,
               {"gear_ratio",
                "rotor_inertia_kg_m2",
                "rotor_transverse_inertia_kg_m2",
                "viscous_Nm_s_rad",
                "coulomb_pos_Nm",
                "coulomb_neg_Nm",
                "coulomb_smoothing_rad_s",
                "R_a_ohm",
                "k_t_Nm_A",
                "k_v_V_s_rad",
                "G_v",
                "V_max_V",
                "I_max_A",
                "encoder_cpr",
                "velocity_source",
                "tacho_resolution_rad_s",
                "tacho_noise_rad_s",
                "motor_mass_kg",
                "carrier_link",
                "motor_position_m",
                "motor_axis",
                "dynamic_braking"});
    Drive d;
    {
      const YAML::Node g = node["gear_ratio"];
      if (!g.IsDefined())
        fail(node,
             path + ".gear_ratio: missing (required, " + std::string(detail::kGearRule) + ")");
      d.gear_ratio = number_node(g, path + ".gear_ratio", Range{});
      if (!detail::kGearMagnitude.contains(std::abs(d.gear_ratio))) {
        fail_value(g, path + ".gear_ratio", detail::kGearRule);
      }
    }
    d.rotor_inertia_kg_m2 =
        number(node, path, "rotor_inertia_kg_m2", detail::kRotorInertia, std::nullopt);
    d.rotor_transverse_inertia_kg_m2 =
        number(node, path, "rotor_transverse_inertia_kg_m2", detail::non_negative(10.0), 0.0);
    d.viscous_Nm_s_rad =
        number(node, path, "viscous_Nm_s_rad", detail::kNonNegativeSmall, std::nullopt);
    d.coulomb_pos_Nm = number(node, path, "coulomb_pos_Nm", detail::kNonNegativeSmall, 0.0);
    d.coulomb_neg_Nm = number(node, path, "coulomb_neg_Nm", detail::kNonNegativeSmall, 0.0);
    d.coulomb_smoothing_rad_s =
        number(node, path, "coulomb_smoothing_rad_s", detail::kPositiveSmall, 1.0);
    d.R_a_ohm = number(node, path, "R_a_ohm", detail::kElectrical, std::nullopt);
    d.k_t_Nm_A = number(node, path, "k_t_Nm_A", detail::kElectrical, std::nullopt);
    d.k_v_V_s_rad = number(node, path, "k_v_V_s_rad", detail::kElectrical, std::nullopt);
    d.G_v = number(node, path, "G_v", detail::kElectrical, std::nullopt);
    d.V_max_V = number(node, path, "V_max_V", detail::kElectrical, std::nullopt);
    d.I_max_A = number(node, path, "I_max_A", detail::kElectrical, std::nullopt);
    d.encoder_cpr = integer(node, path, "encoder_cpr", detail::kEncoderCpr);
    {
      const std::string v = string(node, path, "velocity_source", std::nullopt);
      if (v == "tachometer") {
        d.velocity_source = VelocitySource::kTachometer;
      } else if (v == "encoder") {
        d.velocity_source = VelocitySource::kEncoder;
      } else {
        fail_value(node["velocity_source"], path + ".velocity_source",
                   "must be one of: tachometer, encoder");
      }
    }
    d.tacho_resolution_rad_s =
        number(node, path, "tacho_resolution_rad_s", detail::kNonNegativeSmall, 0.0);
    d.tacho_noise_rad_s = number(node, path, "tacho_noise_rad_s", detail::kNonNegativeSmall, 0.0);
    d.motor_mass_kg = number(node, path, "motor_mass_kg", detail::kMass, 0.0);
    {
      const YAML::Node c = node["carrier_link"];
      if (c.IsDefined()) {
        const Range r = detail::closed(0.0, joint_index);
        const double x = number_node(c, path + ".carrier_link", r);
        if (std::floor(x) != x) {
          fail_value(c, path + ".carrier_link", "must be an integer, " + r.describe());
        }
        d.carrier_link = static_cast<int>(x);
      } else {
        d.carrier_link = joint_index;  // the motor sits at its joint, on the preceding link
      }
    }
    d.motor_position_m =
        vec3(node, path, "motor_position_m", detail::kLength, std::optional<Vec3>(Vec3::Zero()));
    d.motor_axis = vec3(node, path, "motor_axis", detail::closed(-1.0, 1.0),
                        std::optional<Vec3>(Vec3::UnitZ()));
    if (std::abs(d.motor_axis.norm() - 1.0) > 1e-6) {
      fail(node["motor_axis"], path + ".motor_axis: " + detail::kAxisRule);
    }
    {
      const YAML::Node b = node["dynamic_braking"];
      if (b.IsDefined()) {
        if (!b.IsScalar() || (b.Scalar() != "true" && b.Scalar() != "false")) {
          fail_value(b, path + ".dynamic_braking", "must be true or false");
        }
        d.dynamic_braking = b.Scalar() == "true";
      }
    }
    return d;
  }

  Brake brake(const YAML::Node& node, const std::string& path) const {
    check_keys(node, path, {"holding_torque_Nm", "engage_delay_s", "release_delay_s"});
    Brake b;
    b.holding_torque_Nm =
        number(node, path, "holding_torque_Nm", detail::kHoldingTorque, std::nullopt);
    b.engage_delay_s = number(node, path, "engage_delay_s", detail::kBrakeDelay, 0.0);
    b.release_delay_s = number(node, path, "release_delay_s", detail::kBrakeDelay, 0.0);
    return b;
  }

  ArmModel model(const YAML::Node& root) const {
    if (!root.IsMap()) fail(root, "the file must be a YAML mapping (name, gravity_m_s2, joints)");
    check_keys(root, "", {"name", "gravity_m_s2", "joints", "payload", "payload_change"});
    ArmModel m;
    m.source = file_;
    m.name = string(root, "", "name", std::nullopt);
    m.gravity_m_s2 = vec3(root, "", "gravity_m_s2", detail::kGravity, std::nullopt);
    const YAML::Node joints = root["joints"];
    if (!joints.IsDefined()) fail(root, "joints: missing (required, a list of 1 to 6 joints)");
    if (!joints.IsSequence() || joints.size() < 1 || joints.size() > kMaxJoints) {
      fail(joints, "joints: must be a list of 1 to " + std::to_string(kMaxJoints) + " joints");
    }
    for (std::size_t k = 0; k < joints.size(); ++k) {
      const YAML::Node j = joints[k];
      const std::string path = "joints[" + std::to_string(k) + "]";
      if (!j.IsMap()) fail_value(j, path, "must be a mapping");
      check_keys(j, path, {"name", "dh", "limits_rad", "link", "drive", "brake"});
      Joint joint;
      joint.name = string(j, path, "name", "joint" + std::to_string(k + 1));
      const YAML::Node dh = map(j, path, "dh", true);
      check_keys(dh, path + ".dh", {"a_m", "alpha_rad", "d_m", "theta_offset_rad"});
      joint.dh.a_m = number(dh, path + ".dh", "a_m", detail::kLength, std::nullopt);
      joint.dh.alpha_rad = number(dh, path + ".dh", "alpha_rad", detail::kAngle, std::nullopt);
      joint.dh.d_m = number(dh, path + ".dh", "d_m", detail::kLength, std::nullopt);
      joint.dh.theta_offset_rad = number(dh, path + ".dh", "theta_offset_rad", detail::kAngle, 0.0);
      const YAML::Node lim = j["limits_rad"];
      if (!lim.IsDefined()) fail(j, path + ".limits_rad: missing (required, [min, max])");
      if (!lim.IsSequence() || lim.size() != 2) {
        fail_value(lim, path + ".limits_rad", "must be [min, max] with min < max");
      }
      joint.q_min_rad = number_node(lim[0], path + ".limits_rad[0]", detail::kAngle);
      joint.q_max_rad = number_node(lim[1], path + ".limits_rad[1]", detail::kAngle);
      if (!(joint.q_min_rad < joint.q_max_rad)) {
        fail(lim, path + ".limits_rad = [" + detail::format_number(joint.q_min_rad) + ", " +
                      detail::format_number(joint.q_max_rad) + "]: must have min < max");
      }
      joint.link = mass_properties(map(j, path, "link", true), path + ".link", true);
      joint.drive = drive(map(j, path, "drive", true), path + ".drive", static_cast<int>(k));
      const YAML::Node br = map(j, path, "brake", false);
      if (br.IsDefined()) joint.brake = brake(br, path + ".brake");
      m.joints.push_back(joint);
    }
    const YAML::Node p = map(root, "", "payload", false);
    if (p.IsDefined()) m.payload = mass_properties(p, "payload", false);
    const YAML::Node pc = map(root, "", "payload_change", false);
    if (pc.IsDefined()) {
      check_keys(pc, "payload_change", {"time_s", "mass_kg", "com_m", "inertia_kg_m2"});
      m.has_payload_change = true;
      m.payload_change.time_s = number(pc, "payload_change", "time_s", detail::kTime, std::nullopt);
      m.payload_change.payload.mass_kg =
          number(pc, "payload_change", "mass_kg", detail::kMass, std::nullopt);
      m.payload_change.payload.com_m =
          vec3(pc, "payload_change", "com_m", detail::kLength, std::optional<Vec3>(Vec3::Zero()));
      m.payload_change.payload.inertia_kg_m2 =
          inertia(pc, "payload_change", "inertia_kg_m2", false);
    }
    return m;
  }

 private:
  std::string file_;
};

[[noreturn]] void fail_code(const ArmModel& m, const std::string& message) {
  throw ModelError((m.source.empty() ? std::string("<model>") : m.source) + ": " + message);
}

void check_range(const ArmModel& m, double x, const std::string& path, const Range& r) {
  if (!r.contains(x)) fail_code(m, path + " = " + detail::format_number(x) + ": " + r.describe());
}

void check_mass_properties(const ArmModel& m, const MassProperties& mp, const std::string& path) {
  check_range(m, mp.mass_kg, path + ".mass_kg", detail::kMass);
  for (int k = 0; k < 3; ++k) {
    check_range(m, mp.com_m[k], path + ".com_m[" + std::to_string(k) + "]", detail::kLength);
  }
  if (!is_psd_inertia(mp.inertia_kg_m2)) {
    fail_code(m, path + ".inertia_kg_m2: " + detail::kInertiaRule);
  }
}

}  // namespace

void validate_model(const ArmModel& m) {
  if (m.joints.empty() || m.dof() > kMaxJoints) {
    fail_code(m, "joints: must be a list of 1 to " + std::to_string(kMaxJoints) + " joints");
  }
  for (int k = 0; k < 3; ++k) {
    check_range(m, m.gravity_m_s2[k], "gravity_m_s2[" + std::to_string(k) + "]", detail::kGravity);
  }
  for (int i = 0; i < m.dof(); ++i) {
    const Joint& j = m.joints[static_cast<std::size_t>(i)];
    const std::string p = "joints[" + std::to_string(i) + "]";
    check_range(m, j.dh.a_m, p + ".dh.a_m", detail::kLength);
    check_range(m, j.dh.alpha_rad, p + ".dh.alpha_rad", detail::kAngle);
    check_range(m, j.dh.d_m, p + ".dh.d_m", detail::kLength);
    check_range(m, j.dh.theta_offset_rad, p + ".dh.theta_offset_rad", detail::kAngle);
    check_range(m, j.q_min_rad, p + ".limits_rad[0]", detail::kAngle);
    check_range(m, j.q_max_rad, p + ".limits_rad[1]", detail::kAngle);
    if (!(j.q_min_rad < j.q_max_rad)) fail_code(m, p + ".limits_rad: must have min < max");
    check_mass_properties(m, j.link, p + ".link");
    const Drive& d = j.drive;
    const std::string q = p + ".drive";
    if (!detail::kGearMagnitude.contains(std::abs(d.gear_ratio))) {
      fail_code(
          m, q + ".gear_ratio = " + detail::format_number(d.gear_ratio) + ": " + detail::kGearRule);
    }
    check_range(m, d.rotor_inertia_kg_m2, q + ".rotor_inertia_kg_m2", detail::kRotorInertia);
    check_range(m, d.rotor_transverse_inertia_kg_m2, q + ".rotor_transverse_inertia_kg_m2",
                detail::non_negative(10.0));
    check_range(m, d.viscous_Nm_s_rad, q + ".viscous_Nm_s_rad", detail::kNonNegativeSmall);
    check_range(m, d.coulomb_pos_Nm, q + ".coulomb_pos_Nm", detail::kNonNegativeSmall);
    check_range(m, d.coulomb_neg_Nm, q + ".coulomb_neg_Nm", detail::kNonNegativeSmall);
    check_range(m, d.coulomb_smoothing_rad_s, q + ".coulomb_smoothing_rad_s",
                detail::kPositiveSmall);
    check_range(m, d.R_a_ohm, q + ".R_a_ohm", detail::kElectrical);
    check_range(m, d.k_t_Nm_A, q + ".k_t_Nm_A", detail::kElectrical);
    check_range(m, d.k_v_V_s_rad, q + ".k_v_V_s_rad", detail::kElectrical);
    check_range(m, d.G_v, q + ".G_v", detail::kElectrical);
    check_range(m, d.V_max_V, q + ".V_max_V", detail::kElectrical);
    check_range(m, d.I_max_A, q + ".I_max_A", detail::kElectrical);
    check_range(m, static_cast<double>(d.encoder_cpr), q + ".encoder_cpr", detail::kEncoderCpr);
    check_range(m, d.tacho_resolution_rad_s, q + ".tacho_resolution_rad_s",
                detail::kNonNegativeSmall);
    check_range(m, d.tacho_noise_rad_s, q + ".tacho_noise_rad_s", detail::kNonNegativeSmall);
    check_range(m, d.motor_mass_kg, q + ".motor_mass_kg", detail::kMass);
    check_range(m, d.carrier_link, q + ".carrier_link", detail::closed(0.0, i));
    if (std::abs(d.motor_axis.norm() - 1.0) > 1e-6) {
      fail_code(m, q + ".motor_axis: " + detail::kAxisRule);
    }
    check_range(m, j.brake.holding_torque_Nm, p + ".brake.holding_torque_Nm",
                detail::kHoldingTorque);
    check_range(m, j.brake.engage_delay_s, p + ".brake.engage_delay_s", detail::kBrakeDelay);
    check_range(m, j.brake.release_delay_s, p + ".brake.release_delay_s", detail::kBrakeDelay);
  }
  check_mass_properties(m, m.payload, "payload");
  if (m.has_payload_change) {
    check_range(m, m.payload_change.time_s, "payload_change.time_s", detail::kTime);
    check_mass_properties(m, m.payload_change.payload, "payload_change");
  }
}

ArmModel load_model_string(const std::string& yaml_text, const std::string& name_for_errors) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::ParserException& e) {
    throw ModelError(name_for_errors + ":" + std::to_string(e.mark.line + 1) +
                     ": YAML syntax error: " + e.msg);
  }
  const input::KeyProblem kp = input::key_problem(root);
  if (kp.found) {
    throw ModelError(name_for_errors + ":" + std::to_string(kp.line) + ": " + kp.field + ": " +
                     kp.what);
  }
  try {
    ArmModel m = Reader(name_for_errors).model(root);
    validate_model(m);  // the same rules once more, on the values as stored
    return m;
  } catch (const YAML::Exception& e) {  // the contract: ModelError and nothing else
    throw ModelError(name_for_errors + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
}

ArmModel load_model_file(const std::string& path) {
  const input::TextFile f = input::read_text_file(path, "model file");
  if (!f.ok) throw ModelError(f.error);
  ArmModel m = load_model_string(f.text, path);
  return m;
}

}  // namespace dservo::sim
