// Subcommands of the `dservo` tool. Each registers itself on the app and returns the exit
// status of its run: 0 success, 1 runtime failure, 2 bad input.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace dservo::tools {

using Runner = std::function<int()>;

Runner add_design_command(CLI::App& app);
Runner add_plan_command(CLI::App& app);
Runner add_run_command(CLI::App& app);
Runner add_plot_command(CLI::App& app);
Runner add_sweep_command(CLI::App& app);
// `dservo status`, `dservo move`, `dservo stop`: one runner for the three subcommands.
Runner add_supervise_commands(CLI::App& app);

}  // namespace dservo::tools
