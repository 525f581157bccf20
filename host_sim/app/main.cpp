// dservo-sim: the plant simulator's command-line front end.
//   dservo-sim dynamics --model FILE --q ... --qd ... --qdd ... [--json] [--rotors]
//   dservo-sim drives   --model FILE [--json] [--grid N]
//   dservo-sim run      --model FILE --bus SPEC --joints 1,2 --duration-s S [...]
// Exit status: 0 success, 2 bad input (command line or model file), 3 `run` ran every cycle but a
// joint's drive faulted, lagged or ended disabled (run_outputs.hpp, joint_problems), 1 anything else.
#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>
#include <utility>
#include <vector>

#include "cli_common.hpp"
#include "commands.hpp"
#include "dservo/sim/model.hpp"

int main(int argc, char** argv) {
  CLI::App app{"dservo-sim: plant simulator of a gear-driven robot arm (models, dynamics)"};
  app.require_subcommand(1, 1);
  std::vector<std::pair<CLI::App*, dservo::sim::cli::Runner>> commands;
  auto add = [&](const char* name, dservo::sim::cli::Runner run) {
    commands.emplace_back(app.get_subcommand(name), std::move(run));
  };
  {
    auto run = dservo::sim::cli::add_dynamics_command(app);
    add("dynamics", std::move(run));
  }
  {
    auto run = dservo::sim::cli::add_drives_command(app);
    add("drives", std::move(run));
  }
  {
    auto run = dservo::sim::cli::add_run_command(app);
    add("run", std::move(run));
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    for (auto& [sub, run] : commands) {
      if (sub->parsed()) return run();
    }
  } catch (const dservo::sim::ModelError& e) {
    std::cerr << "dservo-sim: " << e.what() << "\n";
    return 2;
  } catch (const dservo::sim::cli::UsageError& e) {
    std::cerr << "dservo-sim: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "dservo-sim: error: " << e.what() << "\n";
    return 1;
  }
  return 1;
}
