// `dservo-sim dynamics`: the terms of (1) at one state, to hold the model against other tools.
#include <fmt/format.h>

#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "commands.hpp"
#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"

namespace dservo::sim::cli {
namespace {

struct DynamicsArgs {
  std::string model;
  std::vector<double> q, qd, qdd;
  bool json = false;
  bool rotors = false;
};

std::vector<double> to_std(const JointVector& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

std::string row(const JointVector& v) {
  std::string s;
  for (Eigen::Index i = 0; i < v.size(); ++i) s += fmt::format("{:>16.9g}", v[i]);
  return s;
}

int run(const DynamicsArgs& a) {
  const ArmModel model = load_model_file(a.model);
  const JointVector q = joint_vector("--q", a.q, model, -100.0, 100.0, "rad");
  const JointVector qd = joint_vector("--qd", a.qd, model, -1e4, 1e4, "rad/s");
  const JointVector qdd = joint_vector("--qdd", a.qdd, model, -1e6, 1e6, "rad/s^2");
  const Dynamics dyn(model, a.rotors ? RotorTerms::kIncluded : RotorTerms::kExcluded);
  JointMatrix B;
  JointVector c_qd, g, tau;
  dyn.terms(q, qd, B, c_qd, g);
  dyn.inverse_dynamics(q, qd, qdd, tau);
  const int n = model.dof();
  if (a.json) {
    nlohmann::json j;
    j["model"] = model.name;
    j["dof"] = n;
    j["q"] = to_std(q);
    j["qd"] = to_std(qd);
    j["qdd"] = to_std(qdd);
    nlohmann::json rows = nlohmann::json::array();
    for (int i = 0; i < n; ++i) rows.push_back(to_std(B.row(i).transpose()));
    j["B"] = rows;
    j["C_qd"] = to_std(c_qd);
    j["g"] = to_std(g);
    j["tau"] = to_std(tau);
    j["rotor_inertia_included"] = a.rotors;
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << fmt::format("model {} ({}), {} joints, rotor inertia {}\n", model.name, model.source,
                           n, a.rotors ? "included" : "excluded");
  std::cout << fmt::format("q [rad]            {}\n", row(q));
  std::cout << fmt::format("qd [rad/s]         {}\n", row(qd));
  std::cout << fmt::format("qdd [rad/s^2]      {}\n", row(qdd));
  std::cout << "B(q) [kg m^2]\n";
  for (int i = 0; i < n; ++i) {
    std::cout << fmt::format("                   {}\n", row(B.row(i).transpose()));
  }
  std::cout << fmt::format("C(q,qd) qd [N m]   {}\n", row(c_qd));
  std::cout << fmt::format("g(q) [N m]         {}\n", row(g));
  std::cout << fmt::format("tau [N m]          {}\n", row(tau));
  return 0;
}

}  // namespace

Runner add_dynamics_command(CLI::App& app) {
  auto args = std::make_shared<DynamicsArgs>();
  CLI::App* sub = app.add_subcommand(
      "dynamics", "Print B(q), C(q,qd)qd, g(q) and tau = B qdd + C qd + g at one state");
  sub->add_option("--model", args->model, "Model file (YAML)")->required();
  const char* list_help = " (one value per joint, comma- or space-separated)";
  sub->add_option("--q", args->q, std::string("Joint positions [rad]") + list_help)
      ->required()
      ->delimiter(',');
  sub->add_option("--qd", args->qd, std::string("Joint velocities [rad/s]") + list_help)
      ->required()
      ->delimiter(',');
  sub->add_option("--qdd", args->qdd, std::string("Joint accelerations [rad/s^2]") + list_help)
      ->required()
      ->delimiter(',');
  sub->add_flag("--json", args->json, "Print JSON: B, C_qd, g, tau, rotor_inertia_included");
  sub->add_flag("--rotors", args->rotors,
                "Include the rotors seen through the gears (k_r^2 I_m on the diagonal, rotor "
                "coupling, gyroscopic torques) in B, C qd and tau");
  return [args]() { return run(*args); };
}

}  // namespace dservo::sim::cli
