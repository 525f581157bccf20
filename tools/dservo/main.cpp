#include <cstdio>
#include <map>
#include <string>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"dservo: decentralized joint-servo tools (gain design, ...)", "dservo"};
  app.require_subcommand(1);
  std::map<CLI::App*, dservo::tools::Runner> runners;
  const auto add = [&](dservo::tools::Runner (*f)(CLI::App&)) {
    const std::size_t before = app.get_subcommands({}).size();
    dservo::tools::Runner r = f(app);
    const auto subs = app.get_subcommands({});
    for (std::size_t i = before; i < subs.size(); ++i) runners[subs[i]] = r;  // one runner may own several
  };
  add(&dservo::tools::add_design_command);
  add(&dservo::tools::add_plan_command);
  add(&dservo::tools::add_run_command);
  add(&dservo::tools::add_plot_command);
  add(&dservo::tools::add_sweep_command);
  add(&dservo::tools::add_supervise_commands);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "dservo: %s\n", e.what());
    std::fprintf(stderr, "Run with --help for the options.\n");
    return 2;
  }
  for (auto& [sub, run] : runners) {
    if (sub->parsed()) return run();
  }
  return 2;
}
