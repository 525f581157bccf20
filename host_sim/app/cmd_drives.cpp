// `dservo-sim drives`: per-joint data for the gain design of the paper (Fig. 2, (8)).
#include <fmt/format.h>

#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_common.hpp"
#include "commands.hpp"
#include "dservo/sim/design.hpp"
#include "dservo/sim/model.hpp"

namespace dservo::sim::cli {
namespace {

struct DrivesArgs {
  std::string model;
  bool json = false;
  int grid = 7;
};

int run(const DrivesArgs& a) {
  const ArmModel model = load_model_file(a.model);
  if (a.grid < 1 || a.grid > 50) {
    throw UsageError(fmt::format("--grid = {}: must be an integer in [1, 50]", a.grid));
  }
  const auto data = drive_design_data(model, a.grid);
  if (a.json) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& d : data) {
      j.push_back({{"R_a_ohm", d.R_a_ohm},
                   {"k_t_Nm_A", d.k_t_Nm_A},
                   {"k_v_V_s_rad", d.k_v_V_s_rad},
                   {"G_v", d.G_v},
                   {"I_m_kg_m2", d.I_m_kg_m2},
                   {"k_r", d.k_r},
                   {"F_m_Nm_s_rad", d.F_m_Nm_s_rad},
                   {"b_bar_kg_m2", d.b_bar_kg_m2},
                   {"I_T_kg_m2", d.I_T_kg_m2},
                   {"T_m_s", d.T_m_s},
                   {"k_m_rad_V_s", d.k_m_rad_V_s}});
    }
    std::cout << nlohmann::json{{"model", model.name}, {"grid", a.grid}, {"joints", j}}.dump(2)
              << "\n";
    return 0;
  }
  std::cout << fmt::format("model {} ({}); b_bar = mean of B_ii over a {}-point grid per joint\n",
                           model.name, model.source, a.grid);
  std::cout << fmt::format("{:>3} {:>9} {:>9} {:>9} {:>6} {:>10} {:>10} {:>12} {:>12} {:>10}\n",
                           "j", "R_a[ohm]", "k_t", "k_v", "G_v", "I_m", "k_r", "b_bar", "I_T",
                           "T_m[s]");
  for (std::size_t i = 0; i < data.size(); ++i) {
    const auto& d = data[i];
    std::cout << fmt::format(
        "{:>3} {:>9.4g} {:>9.4g} {:>9.4g} {:>6.3g} {:>10.4g} {:>10.6g} {:>12.6g} {:>12.6g} "
        "{:>10.4g}\n",
        i + 1, d.R_a_ohm, d.k_t_Nm_A, d.k_v_V_s_rad, d.G_v, d.I_m_kg_m2, d.k_r, d.b_bar_kg_m2,
        d.I_T_kg_m2, d.T_m_s);
  }
  return 0;
}

}  // namespace

Runner add_drives_command(CLI::App& app) {
  auto args = std::make_shared<DrivesArgs>();
  CLI::App* sub =
      app.add_subcommand("drives", "Print per-joint motor data for gain design (incl. b_bar, T_m)");
  sub->add_option("--model", args->model, "Model file (YAML)")->required();
  sub->add_flag("--json", args->json, "Print JSON");
  sub->add_option("--grid", args->grid, "Grid points per joint for the average inertia b_bar")
      ->capture_default_str();
  return [args]() { return run(*args); };
}

}  // namespace dservo::sim::cli
